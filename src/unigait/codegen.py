"""Compile CasADi functions to C shared libraries, cached on disk.

The cache key is a hash of the generated C source (it already encodes the robot and the problem's
structure), the unigait version and the compiler flags, so a cached library is only reused for
exactly the same function.  Where no C compiler is found, the function runs in CasADi's virtual
machine and a warning says so.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path

import casadi as ca

from unigait import __version__

FLAGS = ("-O2", "-fPIC", "-shared", "-march=native")


def cache_dir() -> Path:
    """``$UNIGAIT_CACHE`` or ``~/.cache/unigait``."""
    root = os.environ.get("UNIGAIT_CACHE") or Path.home() / ".cache" / "unigait"
    return Path(root)


def compiler() -> str | None:
    for cc in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cc and shutil.which(cc):
            return cc
    return None


def compile_function(fn: ca.Function, *, flags: tuple[str, ...] = FLAGS) -> ca.Function:
    """Return ``fn`` compiled to native code (same name, inputs and outputs)."""
    cc = compiler()
    if cc is None:
        warnings.warn(f"no C compiler found: {fn.name()} runs in CasADi's virtual machine (slower)")
        return fn
    with tempfile.TemporaryDirectory() as tmp:
        cname = f"{fn.name()}.c"
        gen = ca.CodeGenerator(cname, {"with_header": False})
        gen.add(fn)
        gen.generate(tmp + os.sep)
        source = Path(tmp, cname).read_bytes()
        key = hashlib.sha256(source + __version__.encode() + " ".join(flags).encode()).hexdigest()[:16]
        lib = cache_dir() / f"{fn.name()}_{key}.so"
        if not lib.exists():
            lib.parent.mkdir(parents=True, exist_ok=True)
            partial = lib.with_suffix(f".{os.getpid()}.tmp")
            subprocess.run([cc, *flags, Path(tmp, cname), "-o", partial, "-lm"], check=True,
                           capture_output=True)
            partial.replace(lib)  # atomic: a half-written library is never picked up
    return ca.external(fn.name(), str(lib))
