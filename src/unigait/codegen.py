"""Compile CasADi functions to C shared libraries, cached on disk.

``compile_function``: the cache key is a hash of the generated C source (it already encodes the
robot and the problem's structure), the unigait version and the compiler flags, so a cached
library is only reused for exactly the same function.  ``cached_function``: the key is a caller's
identity of the function (e.g. the serialised function it is derived from), so a cached library
is loaded without building, or generating code for, the function at all.  Where no C compiler is
found, the function runs in CasADi's virtual machine and a warning says so.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path

import casadi as ca

from unigait import __version__

FLAGS = ("-O2", "-fPIC", "-shared", "-march=native")
#: For functions of more than ``BIG`` instructions: gcc -O2 takes minutes on megabytes of
#: straight-line code, -O1 a fraction of that for nearly the same speed.
BIG_FLAGS = ("-O1", "-fPIC", "-shared", "-march=native")
BIG = 50_000


def cache_dir() -> Path:
    """``$UNIGAIT_CACHE`` or ``~/.cache/unigait``."""
    root = os.environ.get("UNIGAIT_CACHE") or Path.home() / ".cache" / "unigait"
    return Path(root)


def compiler() -> str | None:
    for cc in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cc and shutil.which(cc):
            return cc
    return None


def default_flags(fn: ca.Function) -> tuple[str, ...]:
    """FLAGS, or BIG_FLAGS for a function of more than BIG instructions."""
    try:
        size = fn.n_instructions()
    except RuntimeError:  # not an SX function
        size = 0
    return BIG_FLAGS if size > BIG else FLAGS


def _build_library(fn: ca.Function, cc: str, flags: tuple[str, ...], lib: Path | None) -> Path:
    """Generate C for ``fn`` and compile it to ``lib`` (None: a path keyed by the source hash)."""
    with tempfile.TemporaryDirectory() as tmp:
        cname = f"{fn.name()}.c"
        gen = ca.CodeGenerator(cname, {"with_header": False})
        gen.add(fn)
        gen.generate(tmp + os.sep)
        if lib is None:
            source = Path(tmp, cname).read_bytes()
            key = hashlib.sha256(source + __version__.encode() + " ".join(flags).encode()).hexdigest()[:16]
            lib = cache_dir() / f"{fn.name()}_{key}.so"
        if not lib.exists():
            lib.parent.mkdir(parents=True, exist_ok=True)
            partial = lib.with_suffix(f".{os.getpid()}.tmp")
            subprocess.run([cc, *flags, Path(tmp, cname), "-o", partial, "-lm"], check=True,
                           capture_output=True)
            partial.replace(lib)  # atomic: a half-written library is never picked up
    return lib


def compile_function(fn: ca.Function, *, flags: tuple[str, ...] = FLAGS) -> ca.Function:
    """Return ``fn`` compiled to native code (same name, inputs and outputs)."""
    cc = compiler()
    if cc is None:
        warnings.warn(f"no C compiler found: {fn.name()} runs in CasADi's virtual machine (slower)")
        return fn
    lib = _build_library(fn, cc, flags, None)
    return ca.external(fn.name(), str(lib))


def cached_function(name: str, identity: bytes, build: Callable[[], ca.Function], *,
                    flags: tuple[str, ...] | None = None) -> ca.Function:
    """The function ``build()`` (which must be named ``name``) compiled, from the cache when a
    library of the same ``identity`` (bytes that determine the function completely, e.g. the
    serialised function it is derived from and how) exists: then ``build`` is not called.  With
    no C compiler, ``build()`` itself (CasADi's virtual machine) and a warning."""
    cc = compiler()
    if cc is None:
        warnings.warn(f"no C compiler found: {name} runs in CasADi's virtual machine (slower)")
        return build()
    tag = " ".join(flags) if flags else "default"
    key = hashlib.sha256(identity + __version__.encode() + ca.__version__.encode() + tag.encode()).hexdigest()[:16]
    lib = cache_dir() / f"{name}_{key}.so"
    if not lib.exists():
        fn = build()
        if fn.name() != name:
            raise ValueError(f"built function is named {fn.name()!r}, expected {name!r}")
        _build_library(fn, cc, flags or default_flags(fn), lib)
    return ca.external(name, str(lib))
