"""Compile CasADi functions to C shared libraries, cached on disk.

``compile_function``: the cache key is a hash of the generated C source (it already encodes the
robot and the problem's structure), the unigait version and the compiler flags, so a cached
library is only reused for exactly the same function.  ``cached_function``: the key is a caller's
identity of the function (e.g. the serialised function it is derived from), so a cached library
is loaded without building, or generating code for, the function at all.  Where no C compiler is
found, the function runs in CasADi's virtual machine and a warning says so.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import hashlib
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path

import casadi as ca

from unigait import __version__

FLAGS = ("-O2", "-fPIC", "-shared", "-march=native")
#: For functions of more than ``BIG`` instructions: gcc -O2 takes minutes on megabytes of
#: straight-line code; -Og compiled a node core's Hessian (then 205k instructions) in 10 s instead
#: of 16 s at -O1, and it ran 13 % faster, to the same bits (measured on kid13).  Built as the
#: Jacobian of the gradient it is 161k instructions, about 7 s.
BIG_FLAGS = ("-Og", "-fPIC", "-shared", "-march=native")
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


def _generate(fn: ca.Function, directory: str) -> Path:
    """Write ``fn``'s C source into ``directory``; its path."""
    cname = f"{fn.name()}.c"
    gen = ca.CodeGenerator(cname, {"with_header": False})
    gen.add(fn)
    gen.generate(directory + os.sep)
    return Path(directory, cname)


def _compile_all(jobs: list[tuple[Path, tuple[str, ...], Path]], cc: str, workers: int) -> None:
    """Compile (source, flags, library) jobs with up to ``workers`` compilers at once, largest
    source first; each library is written under a temporary name and renamed when complete, so a
    half-written library is never picked up.  Progress on stderr; CalledProcessError (with the
    compiler's output) if one fails (the others are stopped)."""
    pending = sorted(jobs, key=lambda j: -j[0].stat().st_size)
    running: list[tuple[subprocess.Popen, Path, Path, Path, float]] = []  # proc, log, partial, lib, start
    t0, done = time.perf_counter(), 0
    try:
        while pending or running:
            while pending and len(running) < workers:
                src, flags, lib = pending.pop(0)
                lib.parent.mkdir(parents=True, exist_ok=True)
                partial = lib.with_suffix(f".{os.getpid()}.tmp")
                log = src.with_suffix(".log")
                with open(log, "wb") as out:  # a file, not a pipe: it never fills up and blocks
                    proc = subprocess.Popen([cc, *flags, str(src), "-o", str(partial), "-lm"], stdout=out,
                                            stderr=subprocess.STDOUT)
                running.append((proc, log, partial, lib, time.perf_counter()))
            finished = next((r for r in running if r[0].poll() is not None), None)
            if finished is None:
                time.sleep(0.05)
                continue
            running.remove(finished)
            proc, log, partial, lib, start = finished
            if proc.returncode != 0:
                partial.unlink(missing_ok=True)
                raise subprocess.CalledProcessError(proc.returncode, proc.args, log.read_bytes())
            partial.replace(lib)
            done += 1
            print(f"unigait: compiled {lib.stem.rsplit('_', 1)[0]} ({done}/{len(jobs)}, "
                  f"{time.perf_counter() - start:.1f} s)", file=sys.stderr, flush=True)
    finally:
        for proc, _, partial, _, _ in running:
            proc.kill()
            proc.wait()
            partial.unlink(missing_ok=True)
    if jobs:
        print(f"unigait: {len(jobs)} libraries compiled in {time.perf_counter() - t0:.1f} s "
              f"({workers} at a time), cached in {jobs[0][2].parent}", file=sys.stderr, flush=True)


def workers() -> int:
    """Compilers run at once: ``$UNIGAIT_JOBS`` or the cores this process may use."""
    from unigait.parallel import available_cores

    env = os.environ.get("UNIGAIT_JOBS")
    return max(1, int(env)) if env else available_cores()


def compile_function(fn: ca.Function, *, flags: tuple[str, ...] = FLAGS) -> ca.Function:
    """Return ``fn`` compiled to native code (same name, inputs and outputs); the library is
    keyed by a hash of its C source, the unigait version and the flags."""
    if compiler() is None:
        warnings.warn(f"no C compiler found: {fn.name()} runs in CasADi's virtual machine (slower)")
        return fn
    with tempfile.TemporaryDirectory() as tmp:
        lib = compiled_library(fn.name(), _generate(fn, tmp).read_bytes(), flags)
    return ca.external(fn.name(), str(lib))


_INCLUDE = re.compile(rb'^#include "([^"]+)"[ \t]*$', re.MULTILINE)


def c_source(path: Path) -> bytes:
    """A hand-written C file's text with its local ``#include "file"`` lines (paths relative to
    it) replaced by the files themselves, once each, so that the cache key of
    ``compiled_library`` covers them and the compiler needs no include path."""
    seen: set[Path] = set()

    def inline(p: Path) -> bytes:
        p = p.resolve()
        if p in seen:
            return b""
        seen.add(p)
        return _INCLUDE.sub(lambda m: inline(p.parent / m.group(1).decode()), p.read_bytes())

    return inline(path)


def compiled_library(name: str, source: bytes, flags: tuple[str, ...]) -> Path | None:
    """A shared library of the C ``source`` (hand-written, not generated), compiled with ``flags``
    on first use and cached as ``name_<key>.so`` (key: the source, the unigait version and the
    flags); None where no C compiler is found."""
    cc = compiler()
    if cc is None:
        return None
    key = hashlib.sha256(source + __version__.encode() + " ".join(flags).encode()).hexdigest()[:16]
    lib = cache_dir() / f"{name}_{key}.so"
    if not lib.exists():
        with compile_lock(), tempfile.TemporaryDirectory() as tmp:
            if not lib.exists():  # another process's, meanwhile
                src = Path(tmp, f"{name}.c")
                src.write_bytes(source)
                _compile_all([(src, flags, lib)], cc, 1)
    return lib


class CompiledLibrary:
    """A hand-written C library opened with ctypes: ``compiled_library`` of ``source`` on the first
    call, its entry points' signatures set by ``declare(lib)``; each call returns the same
    ``ctypes.CDLL`` (or what ``loader`` opens: ``ctypes.PyDLL`` for a library that calls
    CPython itself), or None where no C compiler is found.  With ``fallback`` (what runs instead),
    a library that does not compile or load gives a warning and None rather than the error."""

    def __init__(self, name: str, source: Path, flags: tuple[str, ...], declare: Callable[[ctypes.CDLL], None],
                 *, fallback: str | None = None, loader: type = ctypes.CDLL):
        self.name, self.source, self.flags, self.declare, self.fallback = name, source, flags, declare, fallback
        self.loader = loader
        self._lib: ctypes.CDLL | None = None
        self._tried = False

    def __call__(self) -> ctypes.CDLL | None:
        if not self._tried:
            self._tried = True
            try:
                path = compiled_library(self.name, c_source(self.source), self.flags)
            except (OSError, subprocess.CalledProcessError) as exc:
                if self.fallback is None:
                    raise
                warnings.warn(f"unigait: {self.name} did not compile ({exc}); {self.fallback}")
                path = None
            if path is not None:
                try:
                    lib = self.loader(str(path))
                except OSError as exc:  # (e.g. a symbol of the interpreter's that it does not export)
                    if self.fallback is None:
                        raise
                    warnings.warn(f"unigait: {self.name} did not load ({exc}); {self.fallback}")
                    return None
                self.declare(lib)
                self._lib = lib
        return self._lib


@contextlib.contextmanager
def compile_lock() -> Iterator[None]:
    """Held while a process compiles into the cache: one at a time (an exclusive ``flock`` on
    ``cache_dir()/.compile.lock``; none where ``fcntl`` does not exist).  A walk's two processes
    need some of the same libraries: on an empty cache the second waits, then finds them,
    instead of compiling them again beside the first."""
    try:
        import fcntl
    except ImportError:  # Windows: no fork there either, so no second process
        yield
        return
    path = cache_dir() / ".compile.lock"
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _flags_tag(flags: tuple[str, ...] | None) -> str:
    """What the flags contribute to a cache key (the default rule: both flag sets and BIG)."""
    if flags:
        return " ".join(flags)
    return f"default {' '.join(FLAGS)} | {' '.join(BIG_FLAGS)} above {BIG}"


def cached_functions(specs: list[tuple], *, flags: tuple[str, ...] | None = None) -> list[ca.Function]:
    """Several ``cached_function`` at once: (name, identity, build) or (name, identity, build,
    lanes) each; the missing libraries are generated one by one, then compiled side by side
    (``workers()`` compilers at once).  With ``lanes`` > 0 the library is the lane-vectorised batch
    function ``name`` of ``build()`` (``unigait.vectorize``: the interface of ``build().map(lanes)``,
    which is what runs where no compiler is found).  Each compiled Function has the path of its
    library as ``.library``."""
    from unigait import vectorize

    specs = [(*s, 0) if len(s) == 3 else tuple(s) for s in specs]
    cc = compiler()
    if cc is None:
        warnings.warn(f"no C compiler found: {', '.join(s[0] for s in specs)} run in CasADi's virtual "
                      "machine (slower)")
        return [build().map(lanes) if lanes else build() for _, _, build, lanes in specs]
    tag = _flags_tag(flags)
    lane_tag = hashlib.sha256(vectorize.identity()).hexdigest()[:16]
    libs = []
    for name, identity, _, lanes in specs:
        how = f"{tag} lanes {lanes} {lane_tag}" if lanes else tag
        key = hashlib.sha256(identity + __version__.encode() + ca.__version__.encode() + how.encode()).hexdigest()[:16]
        libs.append(cache_dir() / f"{name}_{key}.so")
    missing = [k for k, lib in enumerate(libs) if not lib.exists()]
    if missing:
        with compile_lock():
            missing = [k for k in missing if not libs[k].exists()]  # another process's, meanwhile
            if missing:
                _compile_missing(specs, libs, missing, flags, cc)
    out = []
    for (name, _, _, _), lib in zip(specs, libs):
        fn = ca.external(name, str(lib))
        fn.library = lib  # for callers that run its C entry point themselves (unigait.assembly.batch)
        out.append(fn)
    return out


def _compile_missing(specs: list[tuple], libs: list[Path], missing: list[int], flags: tuple[str, ...] | None,
                     cc: str) -> None:
    """Generate and compile the libraries ``libs[k]`` of ``specs[k]`` for k in ``missing``."""
    from unigait import vectorize

    print(f"unigait: generating and compiling {len(missing)} derivative libraries (once per robot "
          "and model, then cached)", file=sys.stderr, flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        jobs = []
        for k in missing:
            name, _, build, lanes = specs[k]
            fn = build()
            sub = Path(tmp, str(k))
            sub.mkdir()
            if lanes:
                src = sub / f"{name}.c"
                src.write_text(vectorize.lane_source(fn, name, lanes)[0])
                jobs.append((src, flags or vectorize.LANE_FLAGS, libs[k]))
                continue
            if fn.name() != name:
                raise ValueError(f"built function is named {fn.name()!r}, expected {name!r}")
            jobs.append((_generate(fn, str(sub)), flags or default_flags(fn), libs[k]))
        _compile_all(jobs, cc, workers())


def cached_function(name: str, identity: bytes, build: Callable[[], ca.Function], *,
                    flags: tuple[str, ...] | None = None) -> ca.Function:
    """The function ``build()`` (which must be named ``name``) compiled, from the cache when a
    library of the same ``identity`` (bytes that determine the function completely, e.g. the
    serialised function it is derived from and how) exists: then ``build`` is not called.  With
    no C compiler, ``build()`` itself (CasADi's virtual machine) and a warning."""
    return cached_functions([(name, identity, build)], flags=flags)[0]


@functools.cache
def source_digest() -> bytes:
    """sha256 of every Python file of the unigait package (their paths and bytes) and CasADi's
    version: a change to any of them changes the key of every ``saved_function``."""
    root = Path(__file__).parent
    h = hashlib.sha256(ca.__version__.encode())
    for path in sorted(root.rglob("*.py")):
        h.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes())
    return h.digest()


def saved_function(name: str, identity: bytes, build: Callable[[], ca.Function]) -> ca.Function:
    """The CasADi function ``build()`` makes, kept in ``cache_dir()/functions``, keyed by
    ``name``, ``identity`` (what it depends on besides unigait's code: a robot's
    ``SymbolicModel.fingerprint``) and ``source_digest()``; loaded from there when present.  A
    node function's SX graph takes 0.15-0.3 s to build in Python and 10 ms to load, so a new
    process plans its first gait about 0.7 s sooner.  A file that cannot be read is built again;
    where the cache cannot be written the function is only built.  Written under a temporary
    name and renamed, so a half-written file is never loaded; the same function (name and
    identity) saved by other sources is removed then, so edits do not pile files up."""
    who = hashlib.sha256(name.encode() + b"\0" + identity).hexdigest()[:12]
    key = hashlib.sha256(who.encode() + source_digest()).hexdigest()[:16]
    path = cache_dir() / "functions" / f"{name}_{who}_{key}.casadi"
    if path.exists():
        try:
            return ca.Function.load(str(path))
        except RuntimeError:
            pass
    fn = build()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        partial = path.with_name(f"{path.name}.{os.getpid()}.partial")
        fn.save(str(partial))
        os.replace(partial, path)
        for old in path.parent.glob(f"{name}_{who}_*.casadi"):  # the same function of older sources
            if old != path:
                old.unlink(missing_ok=True)
    except (OSError, RuntimeError):
        pass
    return fn
