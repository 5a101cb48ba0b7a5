"""The compiled-library cache: libraries compiled side by side, reused without rebuilding, and
nothing left on disk when a compile fails."""

from __future__ import annotations

import subprocess
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from unigait.codegen import cached_functions, compiler

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler")


def _specs(built: list[str]):
    x = ca.SX.sym("x", 3)
    exprs = {"cg_a": ca.sin(x) * x[0], "cg_b": ca.dot(x, x) * ca.exp(x), "cg_c": ca.cumsum(x) ** 3}

    def builder(name):
        def build():
            built.append(name)
            return ca.Function(name, [x], [exprs[name]])
        return build

    return [(name, f"test {name}".encode(), builder(name)) for name in exprs], exprs, x


def test_libraries_are_compiled_once_and_match_the_virtual_machine(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("UNIGAIT_CACHE", str(tmp_path))
    monkeypatch.setenv("UNIGAIT_JOBS", "2")
    built: list[str] = []
    specs, exprs, x = _specs(built)
    fns = cached_functions(specs)
    assert sorted(built) == ["cg_a", "cg_b", "cg_c"]
    assert "3 libraries compiled" in capsys.readouterr().err
    v = np.array([0.3, -1.2, 2.0])
    for fn, name in zip(fns, exprs):
        ref = ca.Function("ref", [x], [exprs[name]])(v)
        assert np.allclose(np.array(fn(v)), np.array(ref), rtol=1e-14, atol=0)
    assert len(list(tmp_path.glob("*.so"))) == 3
    # the second time every library is found by its identity: nothing is built or compiled
    again = cached_functions(specs)
    assert sorted(built) == ["cg_a", "cg_b", "cg_c"]
    assert capsys.readouterr().err == ""
    assert np.allclose(np.array(again[1](v)), np.array(fns[1](v)))


def test_a_failed_compile_leaves_no_library(tmp_path, monkeypatch):
    monkeypatch.setenv("UNIGAIT_CACHE", str(tmp_path))
    specs, _, _ = _specs([])
    with pytest.raises(subprocess.CalledProcessError):
        cached_functions(specs, flags=("-fPIC", "-shared", "--no-such-compiler-flag"))
    assert [p.name for p in tmp_path.iterdir()] == [".compile.lock"]  # no library, whole or half


def test_lane_libraries_equal_the_scalar_map(tmp_path, monkeypatch):
    """A lane-vectorised batch (unigait.vectorize) gives fn.map(lanes)'s numbers, for a function it
    rewrites (arithmetic, sin, cos, constants) and for one it evaluates column by column (fmax)."""
    from unigait.vectorize import lane_source

    monkeypatch.setenv("UNIGAIT_CACHE", str(tmp_path))
    z, p = ca.SX.sym("z", 3), ca.SX.sym("p", 2)
    smooth = ca.Function("lane_smooth", [z, p], [ca.vertcat(ca.sin(z[0]) * p[1] - 2.5 * z[2], ca.cos(z[1] / p[0]),
                                                            z[0] * z[1] * z[2])])
    kinked = ca.Function("lane_kinked", [z, p], [ca.fmax(z, p[0]) * ca.sin(z)])
    assert lane_source(smooth, "s_x4", 4)[1] and not lane_source(kinked, "k_x4", 4)[1]
    specs = [(f"{fn.name()}_x4", fn.name().encode(), (lambda fn=fn: fn), 4) for fn in (smooth, kinked)]
    rng = np.random.default_rng(3)
    Z, P = rng.standard_normal((3, 8)), rng.uniform(0.5, 2.0, (2, 8))
    for fn, lanes in zip((smooth, kinked), cached_functions(specs)):
        assert lanes.size_in(0) == (3, 4) and lanes.sparsity_out(0) == fn.map(4).sparsity_out(0)
        got = np.array(lanes.map(2)(Z, P))
        assert np.allclose(got, np.array(fn.map(8)(Z, P)), rtol=1e-15, atol=1e-15)
    assert len(list(tmp_path.glob("*.so"))) == 2


def test_without_a_compiler_lane_specs_run_the_scalar_map(tmp_path, monkeypatch):
    """No C compiler: a warning, nothing on disk, and a lane spec is its function mapped over the
    lanes (the same interface as the library it stands for)."""
    import unigait.codegen as cg

    monkeypatch.setenv("UNIGAIT_CACHE", str(tmp_path))
    monkeypatch.setattr(cg, "compiler", lambda: None)
    z = ca.SX.sym("z", 2)
    fn = ca.Function("nocc", [z], [ca.sin(z) * z[1]])
    with pytest.warns(UserWarning, match="no C compiler"):
        (lanes,) = cg.cached_functions([("nocc_x4", b"nocc", lambda: fn, 4)])
    Z = np.random.default_rng(5).standard_normal((2, 4))
    assert lanes.size_in(0) == (2, 4)
    assert np.allclose(np.array(lanes(Z)), np.array(fn.map(4)(Z)), rtol=0, atol=0)
    assert list(tmp_path.iterdir()) == []


def test_the_compile_lock_excludes_other_processes(tmp_path, monkeypatch):
    """One process compiles into the cache at a time (a walk's two processes need some of the
    same libraries): a second process waits for the lock until the first lets it go."""
    import multiprocessing
    import time

    from unigait.codegen import compile_lock
    from unigait.parallel import can_fork

    if not can_fork():
        pytest.skip("no fork")
    monkeypatch.setenv("UNIGAIT_CACHE", str(tmp_path))
    ctx = multiprocessing.get_context("fork")
    held, released = ctx.Event(), ctx.Value("d", 0.0)

    def hold():
        with compile_lock():
            held.set()
            time.sleep(0.5)
            released.value = time.time()

    proc = ctx.Process(target=hold)
    proc.start()
    assert held.wait(10)
    with compile_lock():
        got = time.time()
    proc.join()
    assert released.value > 0 and got >= released.value


def test_c_source_inlines_local_includes_once(tmp_path):
    """A hand-written library's local headers become part of its text, so the cache key covers
    them: the shared spin-wait hint of unigait's three C libraries."""
    from unigait import codegen

    (tmp_path / "sub").mkdir()
    (tmp_path / "h.h").write_text("int h(void);\n")
    (tmp_path / "sub" / "a.c").write_text('#include <stdlib.h>\n#include "../h.h"\n#include "../h.h"\nint a;\n')
    text = codegen.c_source(tmp_path / "sub" / "a.c").decode()
    assert text == "#include <stdlib.h>\nint h(void);\n\n\nint a;\n"
    for lib in ("assembly/batch.c", "assembly/kernels.c", "linsol/condensed.c"):
        src = codegen.c_source(Path(codegen.__file__).parent / lib).decode()
        assert "cpu_relax(void)" in src and '#include "' not in src


def test_buffered_calls_a_function_in_place_with_its_values():
    """``Buffered(f)(*args)``: f's values (the same bits as f's own call), arrays of its own
    overwritten by the next call, an empty input allowed, a wrong size refused by input."""
    import casadi as ca
    import numpy as np

    from unigait.buffered import Buffered

    x, y, p = ca.SX.sym("x", 3), ca.SX.sym("y", 2, 2), ca.SX.sym("p", 0)
    f = ca.Function("f", [x, y, p], [ca.sin(x) * ca.sum1(ca.vec(y)), ca.mtimes(y, y)])
    call = Buffered(f)
    a, b = np.array([0.1, 0.2, 0.3]), np.array([[1.0, 2.0], [3.0, 4.0]])
    out = call(a, b, np.zeros(0))
    want = f(a, b, ca.DM(0, 1))
    assert np.array_equal(out[0].ravel(), np.array(want[0]).ravel())
    assert np.array_equal(out[1], np.array(want[1])) and out[1].shape == (2, 2)
    again = call(2 * a, b, np.zeros(0))
    assert again[0] is out[0] and np.array_equal(again[0].ravel(), np.array(f(2 * a, b, ca.DM(0, 1))[0]).ravel())
    call.ins[0][:, 0] = a  # in place, then run
    assert np.array_equal(call.run()[0].ravel(), np.array(want[0]).ravel())
    with pytest.raises(ValueError, match="input 1 has 4 entries, not 3"):
        call(a, a, np.zeros(0))
    with pytest.raises(ValueError, match="sparse"):
        Buffered(ca.Function("s", [x], [ca.diag(x)]))
