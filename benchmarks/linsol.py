"""unigait's condensed KKT solver (``unigait.linsol``) alone: factorisations of KKT matrices of
the dynamic cyclic step's structure, on one thread and on two, medians, and against another
commit's solver built beside it, the two interleaved.

    .venv/bin/python benchmarks/linsol.py [--repeats 400] [--against-commit REV]

The matrices are IPOPT's augmented systems (x, s, c, d) of two solves: the warm re-plan after
+10 % speed (its first round's rows, the view of those near their bounds) and the cold solve of
the preset (its screened rows).  Their sparsity is the NLP's (the Lagrangian's Hessian and the
rows' Jacobian); their values are random, of the same signs as IPOPT's (a Hessian with a
dominant diagonal, slack terms in [0.1, 10]), so that every solver build factors the same
well-conditioned matrix and the residuals compare.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import unigait  # noqa: F401  first: it makes OpenBLAS single-threaded before numpy loads it

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from solve import forget_views, previous_plan  # noqa: E402

from unigait import linsol  # noqa: E402
from unigait.robot import load_robot  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def kkt_of(nlp, rng) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """(n, irn, icn, values) of an augmented system of ``nlp``'s structure (its oracle's Hessian
    and Jacobian sparsity; lower-triangle 1-based triplets, the blocks in IPOPT's order)."""
    from unigait.solve import oracle_of

    orc = oracle_of(nlp)
    H, J = orc.hess_lag.sparsity_out(0), orc.jac_g.sparsity_out(1)
    hr, hc = (np.array(v) for v in H.get_triplet())
    jr, jc = (np.array(v) for v in J.get_triplet())
    eq = nlp.lbg == nlp.ubg
    nx, nc, nd = H.size1(), int(eq.sum()), int((~eq).sum())
    pos = np.empty(eq.size, dtype=int)
    pos[eq] = nx + nd + np.arange(nc)
    pos[~eq] = nx + nd + nc + np.arange(nd)
    sl = np.arange(nd)
    hv = 0.1 * rng.normal(size=hr.size)
    hv[hr == hc] = 0.0
    rows = [hc, np.arange(nx), nx + sl, pos[jr], nx + nd + nc + sl, nx + nd + np.arange(nc), nx + nd + nc + sl]
    cols = [hr, np.arange(nx), nx + sl, jc, nx + sl, nx + nd + np.arange(nc), nx + nd + nc + sl]
    vals = [hv, np.full(nx, 30.0), 10 ** rng.uniform(-1, 1, nd), rng.normal(size=jr.size), -np.ones(nd),
            np.zeros(nc), np.full(nd, -1e-8)]
    return nx + 2 * nd + nc, np.concatenate(rows) + 1, np.concatenate(cols) + 1, np.concatenate(vals)


def matrices() -> dict[str, tuple]:
    """The two solves' KKT structures (``kkt_of``), captured as ``unigait.solve`` makes them."""
    import unigait.solve as S

    robot = load_robot("kid13")
    ws, p1, built = previous_plan(robot, "dynamic", problem=True)
    seen = []
    solve_once = S._solve_once

    def keep(nlp, x0, **kw):
        seen.append(nlp)
        return solve_once(nlp, x0, **kw)

    S._solve_once = keep
    try:
        forget_views(built.nlp)
        problem = built.with_params(p1)
        x0, lam = ws.guess(problem)
        problem.solve(x0, verbose=False, lam_g0=lam)
        warm = seen[-1]
        built.solve(built.initial_guess(), verbose=False)
        cold = seen[-1]
    finally:
        S._solve_once = solve_once
    rng = np.random.default_rng(0)
    return {"dynamic warm re-plan": kkt_of(warm, rng), "dynamic cold": kkt_of(cold, rng)}


def build_of(rev: str, where: Path) -> Path:
    """The solver of commit ``rev`` (its condensed.c and spin.h), compiled as unigait compiles its
    own (``unigait.codegen.compiled_library``, cached)."""
    from unigait.codegen import c_source, compiled_library

    (where / "linsol").mkdir(parents=True, exist_ok=True)
    for rel, dst in (("src/unigait/linsol/condensed.c", "linsol/condensed.c"), ("src/unigait/spin.h", "spin.h")):
        text = subprocess.run(["git", "show", f"{rev}:{rel}"], cwd=ROOT, check=True, capture_output=True).stdout
        (where / dst).write_bytes(text)
    lib = compiled_library("unigait_condensed_other", c_source(where / "linsol" / "condensed.c"), linsol.FLAGS)
    if lib is None:
        raise SystemExit("no C compiler: cannot build the other solver")
    return lib


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=400)
    ap.add_argument("--against-commit", metavar="REV", help="also time this commit's solver, interleaved")
    args = ap.parse_args()
    from unigait.assembly import batch

    builds = {"this": linsol.library()}
    with tempfile.TemporaryDirectory() as tmp:
        if args.against_commit:
            builds[args.against_commit] = build_of(args.against_commit, Path(tmp))
        mats = matrices()
        print(f"kid13 KKT factorisations, {platform.machine()}, medians of {args.repeats}, the builds interleaved")
        print(f"{'matrix':<22s} {'rows':>6s} {'threads':>7s}" + "".join(f" {b[:12]:>12s}" for b in builds)
              + (" ratio" if len(builds) > 1 else "") + "  residual")
        for name, (n, irn, icn, vals) in mats.items():
            rhs = np.random.default_rng(1).normal(size=n)
            for threads in (1, 2):
                solvers, times = {}, {b: [] for b in builds}
                for b, lib in builds.items():
                    linsol.set_threads(str(lib), threads, min_rows=0)
                    solvers[b] = linsol.MA27(n, irn, icn, lib)
                    if solvers[b].analysed != 0:
                        raise SystemExit(f"{b}: the analysis refused the matrix: {solvers[b].error}")
                for _ in range(args.repeats):
                    for b, s in solvers.items():
                        t = time.perf_counter()
                        flag, _, _ = s.factor(vals)
                        times[b].append(time.perf_counter() - t)
                        if flag != 0:
                            raise SystemExit(f"{b}: the factorisation failed (flag {flag})")
                med = {b: 1e6 * statistics.median(v) for b, v in times.items()}
                K = _dense(n, irn, icn, vals)
                res = max(float(np.abs(K @ s.solve(rhs) - rhs).max()) for s in solvers.values())
                ratio = f" {med['this'] / med[args.against_commit]:5.2f}" if len(builds) > 1 else ""
                print(f"{name:<22s} {n:6d} {threads:7d}" + "".join(f" {med[b]:9.1f} us" for b in builds)
                      + ratio + f"  {res:.1e}", flush=True)
        for lib in builds.values():
            linsol.set_threads(str(lib), batch.threads())


def _dense(n: int, irn: np.ndarray, icn: np.ndarray, vals: np.ndarray) -> np.ndarray:
    K = np.zeros((n, n))
    np.add.at(K, (irn - 1, icn - 1), vals)
    return K + K.T - np.diag(np.diag(K))


if __name__ == "__main__":
    main()
