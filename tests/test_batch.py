"""The core derivatives on two threads (``unigait.assembly.batch``) against CasADi's maps of the
same compiled functions: the same bits, on one thread or two, and one thread beside a
side-by-side solve."""

from __future__ import annotations

import sys
import time

import numpy as np
import pytest

from unigait.assembly import batch
from unigait.codegen import compiler
from unigait.gait.params import make_params
from unigait.oracle import Oracle
from unigait.parallel import can_fork, sharing, start_job
from unigait.problem.cyclic import CyclicProblem

pytestmark = pytest.mark.skipif(compiler() is None or batch.library() is None, reason="no C compiler")


@pytest.fixture(scope="module")
def oracles(kid13):
    """(CasADi's maps, the batches) oracles of the reduced static step, and a point."""
    problem = CyclicProblem(kid13, make_params("static", overrides={"sections": 2}))
    maps, batches = Oracle(problem.nlp, batch=False), Oracle(problem.nlp)
    rng = np.random.default_rng(3)
    x0 = problem.initial_guess()
    return maps, batches, (x0 + 0.02 * rng.standard_normal(x0.size), rng.standard_normal(maps.ng), 0.7)


def _values(o: Oracle, point, p: float = 1.0) -> list[np.ndarray]:
    """f, g, grad f, the Jacobian's and the Hessian's nonzeros at the point, time scale p."""
    x, lam, s = point
    f, grad = o.grad_f(x, p)
    g, jac = o.jac_g(x, p)
    return [np.array(v.nonzeros()) for v in (f, grad, g, jac, o.hess_lag(x, p, s, lam))]


def _python_bodies(monkeypatch, oracle: Oracle) -> None:
    """The oracle's batches and kernels run their Python bodies (``eval_buffer``), not the calls
    in C (``calls.c``), for this test."""
    for b in oracle._batches:
        monkeypatch.setattr(b, "_call", None)
    monkeypatch.setattr(oracle._smap, "handle", None)
    for k in (oracle._jac_kernel, oracle._hess_kernel):
        monkeypatch.setattr(k, "_calls", None)


BODIES = pytest.mark.parametrize("bodies", ["C", "Python"])


@BODIES
def test_the_batches_give_the_maps_bits_on_one_thread_or_two(oracles, bodies, monkeypatch):
    maps, batches, point = oracles
    if bodies == "Python":
        _python_bodies(monkeypatch, batches)
    elif batch.calls_library() is None:
        pytest.skip("calls.c does not load here")
    else:
        assert all(b._call for b in batches._batches)
    assert not maps._batches
    names = [b.name() for b in batches._batches]
    assert names == ["core_values", "core_jacobians", "core_vjps", "core_hessians"]
    lay = batches.layout
    assert any(lay.n[k] % batches.cores[k].lanes for k in lay.keys), "a last call padded"
    want = _values(maps, point)
    for threads in (1, 2):
        for b in batches._batches:
            b.threads = threads
            if b.memo:
                b.forget()  # evaluated on these threads, not found in the memo
        got = _values(batches, point)
        for a, b in zip(want, got):
            assert a.shape == b.shape and np.array_equal(a, b)
    for b in batches._batches:
        b.threads = None


@pytest.mark.skipif(not can_fork(), reason="no fork or a single core")
def test_one_thread_beside_a_side_by_side_job(oracles):
    """While a child job runs, the parent and the child each use one thread (``sharing``), and
    the child's batches (which have no worker: fork copies one thread) give the same bits."""
    maps, batches, point = oracles
    want = _values(maps, point)
    assert not sharing() and batch.threads() == 2

    def child(inbox):
        inbox.get()
        return sharing(), batch.threads(), _values(batches, point)

    job = start_job(child)
    assert sharing() and batch.threads() == 1
    here = _values(batches, point)
    job.send("go")
    in_child, threads, there = job.result()
    assert not sharing() and batch.threads() == 2
    assert in_child and threads == 1
    for a, b, c in zip(want, here, there):
        assert np.array_equal(a, b) and np.array_equal(a, c)


def test_without_the_runner_the_oracle_keeps_casadis_maps(oracles, monkeypatch):
    """A runner that does not compile (say, a compiler without pthreads): a warning, and the
    oracle evaluates the cores through CasADi's maps."""
    import subprocess

    def fails(*args, **kwargs):
        raise subprocess.CalledProcessError(1, ["cc"], b"pthread.h: no such file")

    monkeypatch.setattr(batch.library, "_lib", None)
    monkeypatch.setattr(batch.library, "_tried", False)
    monkeypatch.setattr("unigait.codegen.compiled_library", fails)
    with pytest.warns(UserWarning, match="unigait_batch did not compile"):
        assert batch.library() is None
    maps, _, point = oracles
    fresh = Oracle(maps.nlp)
    assert not fresh._batches
    for a, b in zip(_values(maps, point), _values(fresh, point)):
        assert np.array_equal(a, b)


def test_a_batch_whose_other_outputs_are_not_needed(oracles):
    """CasADi passes no buffer for the outputs a graph does not use; the batch still fills the
    ones it does (the others go to spare arrays)."""
    import casadi as ca

    _, batches, _ = oracles
    b = next(f for f in batches._batches if f.name() == "core_hessians")
    Z, W, P = ca.MX.sym("Z", b.size1_in(0)), ca.MX.sym("W", b.size1_in(1)), ca.MX.sym("P", b.size1_in(2))
    last = ca.Function("last", [Z, W, P], [b(Z, W, P)[-1]])
    rng = np.random.default_rng(5)
    z, w = rng.standard_normal(Z.shape[0]), rng.standard_normal(W.shape[0])
    want = np.array(b(z, w, 1.0)[-1].nonzeros())
    assert np.array_equal(np.array(last(z, w, 1.0).nonzeros()), want)


@pytest.mark.parametrize("bodies", ["C", "Python", "Python without memcmp"])
def test_the_memo_answers_the_same_point_and_only_it(oracles, monkeypatch, bodies):
    """The cores' values and Jacobians are kept by x (``CoreBatch``'s memo): the gradient, the
    Jacobian and the Hessian at one x evaluate them once, and a call at another x (or with
    other multipliers) evaluates again, to the maps' bits; in C (``calls.c``) and in the
    batches' Python bodies, also where the C library's memcmp cannot be looked up (the bytes
    compared in Python)."""
    import casadi as ca

    maps, batches, (x, lam, s) = oracles
    if bodies == "C" and batch.calls_library() is None:
        pytest.skip("calls.c does not load here")
    if bodies != "C":
        _python_bodies(monkeypatch, batches)
    if bodies == "Python without memcmp":
        monkeypatch.setattr(batch, "_memcmp", None)
    memo = {b.name(): b for b in batches._batches if b.memo}
    assert sorted(memo) == ["core_jacobians", "core_values"]
    rng = np.random.default_rng(11)
    other = (x + 0.01 * rng.standard_normal(x.size), lam, s)
    for b in memo.values():
        b.forget()
    hits = {k: b.hits for k, b in memo.items()}
    for point in ((x, lam, s), other, (x, lam, s)):
        for a, b in zip(_values(maps, point), _values(batches, point)):
            assert np.array_equal(a, b)
    # per point: values in grad_f, jac_g and hess_lag (two found), the Jacobians in hess_lag
    assert memo["core_values"].hits - hits["core_values"] == 6
    assert memo["core_jacobians"].hits - hits["core_jacobians"] == 3
    # the same x at another time scale (the NLP's parameter): evaluated again, the maps' values
    # there, and at the first scale again after it
    hits = {k: b.hits for k, b in memo.items()}
    for p in (0.8, 1.0):
        for a, b in zip(_values(maps, (x, lam, s), p), _values(batches, (x, lam, s), p)):
            assert np.array_equal(a, b)
    assert memo["core_values"].hits - hits["core_values"] == 2 * 2  # as at a point above: a new scale forgets
    assert not np.array_equal(_values(batches, (x, lam, s), 0.8)[2], _values(batches, (x, lam, s))[2])

    # with multipliers: a memo of the Hessians' jobs against the batch without one
    from unigait.assembly.batch import CoreBatch

    plain = next(f for f in batches._batches if f.name() == "core_hessians")
    kept = CoreBatch("kept_hessians", plain._jobs, plain._nZ, plain.size1_in(1), memo=True, nP=1, smap=plain.smap)
    assert bool(kept._call) == (bodies == "C")  # (a spline map without its C copy: the Python body)
    z = rng.standard_normal(plain.size1_in(0))
    w1, w2 = rng.standard_normal(plain.size1_in(1)), rng.standard_normal(plain.size1_in(1))
    for w in (w1, w2, w1, w1):
        for a, b in zip(plain(z, w, 1.0), kept(z, w, 1.0)):
            assert np.array_equal(np.array(ca.DM(a).nonzeros()), np.array(ca.DM(b).nonzeros()))
    assert kept.hits == 1
    # the spline map inside the batch (``smap``): the same bits as CasADi's S x + c fed to a batch of Z
    S, c = plain.smap.S, plain.smap.c
    of_z = CoreBatch("of_z", plain._jobs, plain._nZ, plain.size1_in(1), nP=1)
    if bodies != "C":
        of_z._call = None
    Z = ca.mtimes(S, ca.DM(z)) + ca.DM(c)
    for a, b in zip(plain(z, w1, 1.0), of_z(Z, w1, 1.0)):
        assert np.array_equal(np.array(ca.DM(a).nonzeros()), np.array(ca.DM(b).nonzeros()))


def test_without_the_c_calls_the_oracle_runs_the_python_bodies_to_the_same_bits(oracles, monkeypatch):
    """Where ``calls.c`` does not load (``calls_library()`` None), an oracle's batches, spline map
    and kernels are built without their C calls and give the same values."""
    maps, batches, point = oracles
    monkeypatch.setattr(batch, "calls_library", lambda: None)
    plain = Oracle(batches.nlp)
    assert plain._smap.handle is None and plain._hess_kernel._calls is None
    assert all(b._call is None for b in plain._batches)
    for a, b in zip(_values(batches, point), _values(plain, point)):
        assert np.array_equal(a, b)


def _code_segments(paths) -> int:
    """Bytes of the executable mappings of the libraries at ``paths`` (``/proc/self/maps``)."""
    total = 0
    with open("/proc/self/maps") as maps:
        for line in maps:
            f = line.split()
            if len(f) >= 6 and "x" in f[1] and f[5] in paths:
                a, b = (int(v, 16) for v in f[0].split("-"))
                total += b - a
    return total


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the code's segments are found on Linux")
def test_the_worker_keeps_the_batches_code_warm_and_the_bits_do_not_change(oracles):
    """Every batch's lane functions are kept warm (at least their executable mappings' bytes);
    the worker reads them while it waits between two-thread runs, not when switched off; the
    outputs are the same bits either way."""
    maps, batches, point = oracles
    paths = {str(j.fn.library) for b in batches._batches for j in b._jobs}
    mapped = _code_segments(paths)  # whole pages: each segment is within two pages of its mapping
    assert mapped > 0 and batch.warm_code(True) >= mapped - 8192 * len(paths)
    want = _values(maps, point)
    try:
        for on in (True, False):
            batch.warm_code(on)
            before = batch.warm_read()
            for _ in range(5):
                for b in batches._batches:
                    b.threads = 2
                    if b.memo:
                        b.forget()
                got = _values(batches, point)
                assert all(np.array_equal(a, c) for a, c in zip(want, got))
                time.sleep(0.002)  # the worker waits (and spins, 10 ms) between runs
            read = batch.warm_read() - before
            assert read > 0 if on else read == 0
    finally:
        batch.warm_code(True)
        for b in batches._batches:
            b.threads = None
