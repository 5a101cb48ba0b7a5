"""Cold solves of the cyclic presets, and the same problems solved the paper's way (SQP with
finite-difference derivatives: CasADi's sqpmethod with forward differences and a BFGS Hessian),
side by side in one run.

    .venv/bin/python benchmarks/solve.py [--presets static dynamic] [--repeats 5] [--fd-limit 600]
    .venv/bin/python benchmarks/solve.py --warm [--repeats 5]         # re-plan after +10 % speed
    .venv/bin/python benchmarks/solve.py --walk 2 4 8 16 [--repeats 5]  # whole walks, and the kick
    .venv/bin/python benchmarks/solve.py --warm --walk 2 [--repeats 5]  # a walk re-planned warm
    .venv/bin/python benchmarks/solve.py --warm-grid [--options JSON ...]  # warm options on ten re-plans
    .venv/bin/python benchmarks/solve.py --hessian [--repeats 5]      # exact Hessian against L-BFGS
    .venv/bin/python benchmarks/solve.py --options '{"alpha_for_y": "max"}' [--repeats 5]  # IPOPT options on a grid
    .venv/bin/python benchmarks/solve.py --breakdown [--repeats 5]    # where an iteration's time goes
    .venv/bin/python benchmarks/solve.py --assembly [--repeats 5]     # the oracle's variants: threads, maps, CasADi's products
    .venv/bin/python benchmarks/solve.py --code-warming [--repeats 5] # the batch worker's code warming off / on
    .venv/bin/python benchmarks/solve.py --lagged-hessian [--repeats 16]  # a warm re-plan's Hessian at every iteration / lagged
    .venv/bin/python benchmarks/solve.py --replans [--repeats 3] [--lags 2 3]  # sixteen warm re-plans around the presets
    .venv/bin/python benchmarks/solve.py --sequence [--repeats 3]    # nine re-plans one after another on one NLP

For each preset: problem build + solver set-up time (the compiled oracle, cached on disk after
the first run), IPOPT wall time, iterations and time per iteration (medians over the repeats), and IPOPT's own split between
function evaluations and the rest (linear solver and IPOPT's internals).  The finite-difference SQP
runs once per preset with a wall-clock limit; if it stops at the limit, the ratio is a lower bound
and is printed with '>'.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from unittest import mock

import unigait  # noqa: F401  first: it makes OpenBLAS single-threaded before numpy loads it

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402

from unigait.gait.params import make_params
from unigait.problem.cyclic import CyclicProblem
from unigait.robot import load_robot
from unigait.solve import solve


def ipopt_run(problem, x0, *, screen: bool = True, ipopt: dict | None = None) -> dict:
    """unigait's own solve: IPOPT on the compiled structured oracle (``unigait.oracle``), with the
    problem's IPOPT options (under ``ipopt``) and (``screen``) its constraint screening
    (``GaitProblem.solve``); without it, every row from the start."""
    if screen:
        res = problem.solve(x0, verbose=False, ipopt=ipopt)
    else:
        res = solve(problem.nlp, x0, verbose=False, ipopt=problem.ipopt(ipopt))
    fun = sum(v for k, v in res.stats.items() if k.startswith("t_wall_nlp_"))
    return {"setup": res.stats["t_setup"], "solve": res.wall_time, "iters": res.iterations, "status": res.status,
            "fun_share": fun / max(res.wall_time, 1e-12),
            "rounds": res.stats.get("screen", {}).get("rounds", 1)}


class FiniteDifferences(ca.Callback):
    """A function CasADi can only evaluate: every derivative it asks for is a forward difference."""

    def __init__(self, name: str, fn: ca.Function):
        ca.Callback.__init__(self)
        self.fn = fn
        self.construct(name, {"enable_fd": True, "fd_method": "forward"})

    def get_n_in(self) -> int:
        return 1

    def get_n_out(self) -> int:
        return 1

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self.fn.size1_in(0), 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(self.fn.size1_out(0), 1)

    def eval(self, arg):
        return [self.fn(arg[0])]


def _fd_sqp_child(preset: str, over: dict, log: str, queue) -> None:
    """Child process: CasADi sqpmethod (the paper's SQP) with forward finite-difference gradients
    and Jacobians (no AD at all) and a BFGS (limited-memory) Hessian, from the same x0."""
    import contextlib
    import os

    robot = load_robot("kid13")
    problem = CyclicProblem(robot, make_params(preset, overrides=over))
    x0 = problem.initial_guess()
    nlp = problem.nlp
    fg = ca.Function("fg", [nlp.x], [nlp.f, nlp.g]).expand()
    F = FiniteDifferences("f_fd", ca.Function("f", [nlp.x], [fg(nlp.x)[0]]).expand())
    G = FiniteDifferences("g_fd", ca.Function("g", [nlp.x], [fg(nlp.x)[1]]).expand())
    X = ca.MX.sym("x", nlp.x.shape[0])
    S = ca.nlpsol("fd_sqp", "sqpmethod", {"x": X, "f": F(X), "g": G(X)},
                  {"hessian_approximation": "limited-memory", "max_iter": 10000, "print_time": False,
                   "qpsol": "qrqp", "qpsol_options": {"print_iter": False, "print_header": False,
                                                      "error_on_fail": False},
                   "print_header": False, "print_status": False})
    with open(log, "w") as fh, contextlib.redirect_stdout(fh):
        os.dup2(fh.fileno(), 1)  # sqpmethod prints its iteration lines from C++
        t0 = time.perf_counter()
        S(x0=x0, lbg=nlp.lbg, ubg=nlp.ubg)
        wall = time.perf_counter() - t0
    st = S.stats()
    queue.put({"solve": wall, "iters": int(st.get("iter_count", -1)), "status": str(st.get("return_status")),
               "done": bool(st.get("success", False))})


def fd_sqp_run(preset: str, over: dict, limit: float) -> dict:
    """Run ``_fd_sqp_child`` with a wall-clock limit; past it the run is stopped and its iteration
    count read from the log."""
    import multiprocessing as mp
    import tempfile

    log = tempfile.NamedTemporaryFile(suffix=".log", delete=False).name
    q = mp.get_context("fork").Queue()
    proc = mp.get_context("fork").Process(target=_fd_sqp_child, args=(preset, over, log, q))
    t0 = time.perf_counter()
    proc.start()
    proc.join(limit)
    if proc.is_alive():
        proc.terminate()
        proc.join()
        lines = [ln for ln in open(log).read().splitlines() if ln.strip()[:1].isdigit()]
        return {"solve": time.perf_counter() - t0, "iters": len(lines), "done": False,
                "status": f"stopped at the {limit:.0f} s limit (includes its own set-up)"}
    return q.get()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", nargs="+", default=["static", "dynamic"])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--fd-limit", type=float, default=600.0, help="wall-clock limit of each FD-SQP run [s]")
    ap.add_argument("--set", nargs="*", default=[], help="parameter overrides name=value for every preset")
    ap.add_argument("--walk", nargs="*", type=int, default=[],
                    help="also plan the paper-walk for these numbers of cyclic steps (e.g. 2 4 8 16) and the kick")
    ap.add_argument("--warm", action="store_true",
                    help="instead: re-plan each preset (with --walk: the paper-walk of N steps) after a 10 %% "
                         "speed change, warm-started against cold")
    ap.add_argument("--change", default="speed=1.1", metavar="NAME=FACTOR",
                    help="with --warm (presets): the re-planned parameter and its factor (default speed=1.1; "
                         "e.g. step_height=1.25)")
    ap.add_argument("--jitter", type=int, default=0, metavar="N",
                    help="with --warm (presets): also N re-plans on the first plan's NLP from the guess with "
                         "every entry times (1 + 1e-13 e), e standard normal: IPOPT's iteration count at the "
                         "rounding level of the guess (mean, median, range)")
    ap.add_argument("--previous", type=int, default=0, metavar="K",
                    help="with --warm (presets): also the re-plan from K first plans, each a cold solve from "
                         "the initial guess times (1 + 1e-6 e) (the first unperturbed): optima that differ "
                         "within IPOPT's tolerance; per plan its iterations and medians, on its own NLP")
    ap.add_argument("--warm-grid", action="store_true",
                    help="instead: ten re-plans (WARM_GRID), warm-started with unigait's options and without "
                         "unigait.warm.WARM_INFEASIBLE_IPOPT (with --options: with each option set over "
                         "unigait.warm.WARM_IPOPT instead), side by side: iterations per piece")
    ap.add_argument("--hessian", action="store_true",
                    help="instead: each preset with IPOPT's exact Hessian (the oracle's) against its limited-memory "
                         "quasi-Newton approximation (L-BFGS), side by side")
    ap.add_argument("--options", nargs="+", type=json.loads, default=[], metavar="JSON",
                    help="instead: IPOPT option sets (JSON objects over each problem's own options) against the "
                         "defaults, on a grid of cyclic steps around the presets (GRID); with --warm-grid, "
                         "option sets over the warm starts' options")
    ap.add_argument("--breakdown", action="store_true",
                    help="instead: per iteration, the time in each derivative and in IPOPT with its linear "
                         "solver, for each preset and the paper walk's pieces")
    ap.add_argument("--code-warming", action="store_true",
                    help="instead: each preset's warm re-plan after +10 %% speed and its cold solve with the batch "
                         "worker's code warming (unigait.assembly.batch.warm_code) off and on, interleaved")
    ap.add_argument("--lagged-hessian", action="store_true",
                    help="instead: each preset's warm re-plan after +10 %% speed with the Lagrangian's Hessian at "
                         "every iteration and at the problem kind's warm_hessian_every, interleaved, from guesses "
                         "perturbed at rounding level")
    ap.add_argument("--replans", action="store_true",
                    help="instead: the sixteen warm cyclic re-plans of REPLANS (the presets' and speeds around "
                         "them, +-10 %%), from --repeats guesses perturbed at rounding level each")
    ap.add_argument("--lags", nargs="+", type=int, default=None, metavar="K",
                    help="with --replans: IPOPT's Hessian at every K-th iteration for each K, interleaved "
                         "(default: CyclicProblem.warm_hessian_every)")
    ap.add_argument("--sequence", action="store_true",
                    help="instead: nine dynamic re-plans one after another on one plan's NLP (SEQUENCE), as "
                         "a process re-planning online pays them")
    ap.add_argument("--assembly", action="store_true",
                    help="instead: the oracle's products by unigait.assembly's compiled kernels against "
                         "CasADi's, solves interleaved, for each preset and the paper walk's start gait")
    args = ap.parse_args()
    # the other modes, first match wins; else the cold solves below
    modes = [(args.breakdown, lambda: breakdown(args.presets, args.repeats)),
             (args.assembly, lambda: assemblies(args.presets, args.repeats)),
             (args.code_warming, lambda: code_warming(args.presets, args.repeats)),
             (args.lagged_hessian, lambda: lagged_hessian(args.presets, args.repeats)),
             (args.replans, lambda: replans(args.repeats, args.lags)),
             (args.sequence, lambda: replan_sequence(args.repeats)),
             (args.warm_grid, lambda: warm_grid(args.options)),
             (bool(args.options), lambda: option_grid(args.options, args.repeats)),
             (args.hessian, lambda: hessians(args.presets, args.repeats)),
             (args.warm and bool(args.walk), lambda: warm_walks(args.walk, args.repeats)),
             (args.warm, lambda: warm(args.presets, args.repeats, args.change, args.jitter, args.previous)),
             (bool(args.walk), lambda: walks(args.walk, args.repeats))]
    for chosen, run in modes:
        if chosen:
            run()
            return
    robot = load_robot("kid13")
    over = {k: float(v) if "." in v else int(v) for k, v in (s.split("=") for s in args.set)}
    print(f"kid13 cyclic step, {platform.machine()}, {args.repeats} repeats (medians)")
    print("IPOPT: screened (GaitProblem.screened_rows, the default) with unigait's condensed KKT solver (the "
          "default, unigait.linsol) and its compiled Hessian assembly (unigait.assembly); side by side, with "
          "MUMPS, with the Hessian assembled by CasADi's sparse products ('CasADi H'), and every row from the start")
    print(f"{'preset':<8s} {'build+setup':>11s} {'IPOPT':>8s} {'iters':>6s} {'rounds':>6s} {'s/iter':>8s} "
          f"{'f-eval share':>12s} {'MUMPS':>8s} {'iters':>6s} {'CasADi H':>8s} {'iters':>6s} {'all rows':>9s} "
          f"{'iters':>6s} {'FD-SQP':>10s} "
          f"{'FD iters':>8s} {'ratio':>8s}")
    for name in args.presets:
        params = make_params(name, overrides=over)
        runs = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            problem = CyclicProblem(robot, params)
            x0 = problem.initial_guess()
            build = time.perf_counter() - t0
            r = ipopt_run(problem, x0)
            r["setup"] += build
            mu = ipopt_run(problem, x0, ipopt={"linear_solver": "mumps"})
            r["mumps_solve"], r["mumps_iters"] = mu["solve"], mu["iters"]
            with mock.patch("unigait.assembly.available", return_value=False):  # CasADi's sparse products
                mx = ipopt_run(problem, x0)
            r["mx_solve"], r["mx_iters"] = mx["solve"], mx["iters"]
            a = ipopt_run(problem, x0, screen=False)
            r["all_solve"], r["all_iters"] = a["solve"], a["iters"]
            runs.append(r)
        keys = ("setup", "solve", "iters", "rounds", "fun_share", "mumps_solve", "mumps_iters", "mx_solve",
                "mx_iters", "all_solve", "all_iters")
        med = {k: statistics.median([r[k] for r in runs]) for k in keys}
        fd = fd_sqp_run(name, over, args.fd_limit)
        ratio = fd["solve"] / med["solve"]  # a lower bound when FD-SQP did not finish
        print(f"{name:<8s} {med['setup']:9.2f} s {med['solve']:6.2f} s {med['iters']:6.0f} {med['rounds']:6.0f} "
              f"{med['solve'] / med['iters']:8.3f} {med['fun_share']:11.0%} {med['mumps_solve']:6.2f} s "
              f"{med['mumps_iters']:6.0f} {med['mx_solve']:6.2f} s {med['mx_iters']:6.0f} {med['all_solve']:7.2f} s "
              f"{med['all_iters']:6.0f} {fd['solve']:8.1f} s "
              f"{fd['iters']:8d} {'>' if not fd['done'] else ' '}{ratio:7.1f}")
        print(f"         IPOPT: {runs[0]['status']};  FD-SQP: {fd['status']}")


def hessians(presets: list[str], repeats: int) -> None:
    """Each preset from the same cold guess, with the exact Lagrangian Hessian (unigait's default)
    and with IPOPT's limited-memory quasi-Newton approximation (``hessian_approximation``
    limited-memory: the oracle's first derivatives only), side by side, medians of ``repeats``:
    IPOPT wall time, iterations, how the solve ended and the cost where it converged.  Every row
    from the start (no constraint screening: a failed screened round would be solved again)."""
    from unigait.solve import SolveError

    robot = load_robot("kid13")
    print(f"kid13 cyclic step, {platform.machine()}, {repeats} repeats (medians); "
          "iteration limit 1000; every row from the start for both")
    print(f"{'preset':<8s} {'Hessian':<15s} {'IPOPT':>8s} {'iters':>6s} {'cost':>10s}  status")
    for name in presets:
        problem = CyclicProblem(robot, make_params(name))
        x0 = problem.initial_guess()
        for label, extra in (("exact", {}), ("limited-memory", {"hessian_approximation": "limited-memory"})):
            runs = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                try:
                    r = solve(problem.nlp, x0, verbose=False, ipopt=problem.ipopt(extra))
                    runs.append((r.wall_time, r.iterations, r.objective, r.status))
                except SolveError as exc:  # not converged: its wall time with the set-up
                    runs.append((time.perf_counter() - t0, exc.iterations, float("nan"), exc.status))
            wall, its = (statistics.median(r[i] for r in runs) for i in (0, 1))
            print(f"{name:<8s} {label:<15s} {wall:6.2f} s {its:6.0f} {runs[0][2]:10.4f}  {runs[0][3]}", flush=True)


def previous_plan(robot, name: str, *, problem: bool = False, change: tuple[str, float] = ("speed", 1.1),
                  base: dict | None = None, perturb: float = 0.0, seed: int = 0):
    """(WarmStart of a cold plan of preset ``name`` (with the overrides ``base``), the parameters of
    that plan with ``change`` (name, factor): 1.1 x its speed by default): the re-plan that
    ``warm`` and ``breakdown`` time; with ``problem``, the planned problem as well (its NLP is the
    one ``GaitProblem.with_params`` re-plans).  perturb > 0: the cold solve starts from the
    initial guess with every entry times (1 + perturb e), e standard normal of ``seed`` (another
    optimum within IPOPT's tolerance)."""
    import tempfile
    from pathlib import Path

    from unigait.plan import plan
    from unigait.warm import WarmStart

    p0 = make_params(name, overrides=base)
    built = CyclicProblem(robot, p0)
    if perturb:
        x0 = built.initial_guess()
        x0 = x0 * (1 + perturb * np.random.default_rng(seed).standard_normal(x0.size))
        built.initial_guess = lambda: x0.copy()  # (what ``plan`` solves from)
    with tempfile.TemporaryDirectory() as tmp:
        plan(robot, built, Path(tmp) / "p0", verbose=False,
             gait={"kind": "cyclic", "preset": name, "parameters": p0.model_dump()})
        ws = WarmStart.from_dir(Path(tmp) / "p0")
    p1 = make_params(name, overrides={**(base or {}), change[0]: change[1] * getattr(p0, change[0])})
    return (ws, p1, built) if problem else (ws, p1)


#: CasADi's wall-time statistics of IPOPT's callbacks: (key, label).
CALLBACKS = (("nlp_hess_l", "Hessian"), ("nlp_jac_g", "Jacobian"), ("nlp_grad_f", "gradient"),
             ("nlp_g", "rows"), ("nlp_f", "cost"))


def breakdown_row(label: str, results: list) -> str:
    """One table row from the SolveResults of one problem: medians per iteration [ms]."""
    per = {key: statistics.median(1e3 * r.stats.get(f"t_wall_{key}", 0.0) / r.iterations for r in results)
           for key, _ in CALLBACKS}
    total = statistics.median(1e3 * r.wall_time / r.iterations for r in results)
    rest = total - sum(per.values())
    return (f"{label:<22s} {results[0].iterations:6d} {total:8.1f}" + "".join(f" {per[k]:9.1f}" for k, _ in CALLBACKS)
            + f" {rest:10.1f}")


def breakdown(presets: list[str], repeats: int) -> None:
    """Where an IPOPT iteration's time goes: per iteration [ms], the Lagrangian Hessian, the
    Jacobian, the gradient, the rows and the cost (CasADi's timings of IPOPT's callbacks into
    unigait's oracle), and the rest (IPOPT itself and its linear solver, unigait.linsol by default),
    medians over ``repeats`` solves: each preset (screened, as planned) cold, then re-planned warm
    after +10 % speed (as ``warm``), and the paper walk's pieces (one after the other, so the two
    cores do not share the work)."""
    from unigait.gait.params import WalkParams
    from unigait.walk import walk_pieces

    robot = load_robot("kid13")
    print(f"kid13, {platform.machine()}, {repeats} repeats (medians); ms per IPOPT iteration")
    print(f"{'problem':<22s} {'iters':>6s} {'total':>8s}" + "".join(f" {lab:>9s}" for _, lab in CALLBACKS)
          + f" {'IPOPT+KKT':>10s}")
    for name in presets:
        problem = CyclicProblem(robot, make_params(name))
        x0 = problem.initial_guess()
        print(breakdown_row(name, [problem.solve(x0, verbose=False) for _ in range(repeats)]), flush=True)
    for name in presets:
        ws, p1 = previous_plan(robot, name)
        problem = CyclicProblem(robot, p1)
        xw, lam = ws.guess(problem)
        print(breakdown_row(f"{name} warm +10 %", [problem.solve(xw, verbose=False, lam_g0=lam) for _ in range(repeats)]),
              flush=True)
    p = make_params("paper-walk", model=WalkParams, overrides={"steps": 1})
    runs = [walk_pieces(robot, p, verbose=False, parallel=False) for _ in range(repeats)]
    for i, piece in enumerate(runs[0]):
        if piece.result is not None:
            print(breakdown_row(f"paper-walk {piece.name}", [r[i].result for r in runs]), flush=True)


#: The variants that ``assemblies`` runs side by side: name -> {what is patched: its stand-in}.
#: The default: the compiled kernels, the core derivatives and the KKT factorisation on two
#: threads; then the factorisation on one thread; then everything on one thread; then CasADi's
#: maps of the cores (one thread); then CasADi's sparse products too.
VARIANTS = {"2 threads": {}, "factor 1": {"unigait.linsol.PARALLEL_ROWS": 1 << 30},
            "1 thread": {"unigait.assembly.batch.threads": lambda: 1},
            "maps": {"unigait.assembly.batch.runnable": lambda fn: False},
            "CasADi": {"unigait.assembly.available": lambda: False}}


def assemblies(presets: list[str], repeats: int) -> None:
    """IPOPT wall time with the variants of ``VARIANTS`` (the compiled kernels with the core
    derivatives and the factorisation on two threads, the default; the factorisation on one
    thread; everything on one thread; CasADi's maps of the cores; and CasADi's sparse products
    too), the solves alternating ``repeats`` times from the same guess
    (so that all see the machine alike), medians: each preset and the paper walk's start gait.
    Also ms per Hessian and Jacobian evaluation (CasADi's timings of IPOPT's callbacks), and the
    ratio of each variant's wall time to the default's."""
    import contextlib

    from unigait.gait.params import WalkParams
    from unigait.problem.sequence import SequenceProblem
    from unigait.walk import walk_pieces

    robot = load_robot("kid13")
    problems = [(name, CyclicProblem(robot, make_params(name))) for name in presets]
    built = {}
    solve_start = SequenceProblem.solve

    def keep(self, x0=None, **kw):  # the walk's start gait, captured as walk_pieces builds it
        built.setdefault("start", self)
        return solve_start(self, x0, **kw)

    with mock.patch.object(SequenceProblem, "solve", keep):
        walk_pieces(robot, make_params("paper-walk", model=WalkParams, overrides={"steps": 1}), verbose=False,
                    parts=("start", "cyclic"), parallel=False)
    problems.append(("paper-walk start", built["start"]))
    print(f"kid13, {platform.machine()}, {repeats} alternating repeats (medians); IPOPT wall time, ms per "
          "evaluation of the Hessian / Jacobian, and the wall time's ratio to the first variant's")
    print(f"{'problem':<18s} {'iters':>6s}" + "".join(f" {v:>10s} {'H ms':>5s} {'J ms':>5s} {'ratio':>5s}"
                                                     for v in VARIANTS))
    for name, problem in problems:
        x0 = problem.initial_guess()
        runs = {v: [] for v in VARIANTS}
        for _ in range(repeats):
            for v, patches in VARIANTS.items():
                with contextlib.ExitStack() as stack:
                    for target, value in patches.items():
                        stack.enter_context(mock.patch(target, value))
                    runs[v].append(problem.solve(x0, verbose=False))
        row, first = f"{name:<18s} {runs['2 threads'][0].iterations:6d}", None
        for v, rs in runs.items():
            wall = statistics.median(r.wall_time for r in rs)
            per = [statistics.median(1e3 * r.stats.get(f"t_wall_{k}", 0.0) / max(r.stats.get(f"n_call_{k}", 1), 1)
                                     for r in rs) for k in ("nlp_hess_l", "nlp_jac_g")]
            first = first or wall
            row += f" {wall:8.2f} s {per[0]:5.1f} {per[1]:5.1f} {wall / first:5.2f}"
        print(row, flush=True)


#: Cyclic steps an IPOPT option has to help on, not only the presets: (preset, overrides).
GRID = [("dynamic", {}), ("static", {}), ("dynamic", {"speed": 0.3}), ("dynamic", {"speed": 0.5}),
        ("static", {"speed": 0.1}), ("static", {"step_height": 0.05}), ("dynamic", {"step_length": 0.17}),
        ("dynamic", {"double_support": 0.2}), ("static", {"double_support": 0.4}), ("dynamic", {"squat": 0.03}),
        ("static", {"lateral_coordination": False})]


def option_grid(option_sets: list[dict], repeats: int) -> None:
    """Each case of GRID from its cold guess with unigait's IPOPT options and with each option set
    over them (screening as in a plan), side by side: iterations, IPOPT wall time (median of
    ``repeats``) and cost per case; then the iterations and times summed over the grid (a failed
    solve counts 1000 iterations).  An option that helps the two presets can still cost on the
    grid: that is what this measures."""
    from unigait.solve import SolveError

    robot = load_robot("kid13")
    sets = [{}] + option_sets
    print(f"kid13 cyclic step, {platform.machine()}, {repeats} repeat(s) (medians); option sets over each "
          "problem's own IPOPT options:")
    for i, o in enumerate(sets):
        print(f"  [{i}] {json.dumps(o) if o else 'unigait defaults'}")
    print(f"{'case':<40s}" + "".join(f" {f'[{i}] iters  IPOPT      cost':>28s}" for i in range(len(sets))))
    its = [0] * len(sets)
    wall = [0.0] * len(sets)
    for name, over in GRID:
        problem = CyclicProblem(robot, make_params(name, overrides=over))
        x0 = problem.initial_guess()
        line = f"{name + ' ' + json.dumps(over):<40s}"
        for i, o in enumerate(sets):
            try:
                runs = [problem.solve(x0, verbose=False, ipopt=o) for _ in range(repeats)]
                w = statistics.median(run.wall_time for run in runs)
                its[i] += runs[0].iterations
                wall[i] += w
                line += f" {runs[0].iterations:9d} {w:6.2f} s {runs[0].objective:9.4f}"
            except SolveError as exc:
                its[i] += 1000
                line += f" {'failed (' + str(exc.iterations) + ')':>27s}"
        print(line, flush=True)
    print(f"{'sum over the grid':<40s}" + "".join(f" {n:9d} {w:6.2f} s {'':9s}" for n, w in zip(its, wall)))


def warm(presets: list[str], repeats: int, change: str = "speed=1.1", jitter: int = 0, previous: int = 0) -> None:
    """Plan each preset (cold), then re-plan it at 1.1 x its speed (``change``: another parameter
    and factor, NAME=FACTOR): warm-started from the first
    plan (``unigait.warm``: primal and, for the same rows, dual) against cold, side by side,
    medians of ``repeats``.  Times are IPOPT wall times; 'guess' is the warm start's mapping, and
    'build' and 'set-up' what a warm re-plan costs besides IPOPT in a process that has planned
    before (``CyclicProblem``, and the solver's set-up, its oracle where it is new:
    ``stats["t_setup"]``); 'in all' is the
    re-plan's wall time from the new parameters to the solution (``problem.solve``, screening
    and its row checks included).  Row 'reused': the same warm re-plan on the first plan's NLP
    (``GaitProblem.with_params``: at a new time scale, or with new row values; 'build' is that
    call; the view of its rows near their bounds built anew each time, ``forget_views``),
    interleaved.  ``jitter``: see ``jitter_iterations``; ``previous``: see ``from_previous_plans``."""
    robot = load_robot("kid13")
    what, factor = change.split("=")
    print(f"kid13 re-plan after {what} x {float(factor)}, {platform.machine()}, {repeats} repeats (medians)")
    print(f"{'preset':<8s} {'re-plan':<8s} {'cold':>9s} {'iters':>6s} {'warm':>9s} {'iters':>6s} {'ratio':>6s} "
          f"{'guess':>8s} {'build':>8s} {'set-up':>8s} {'in all':>8s}")
    for name in presets:
        ws, p1, built = previous_plan(robot, name, problem=True, change=(what, float(factor)))
        cold, rows = [], {"built": [], "reused": []}
        for _ in range(repeats):
            for how in rows:
                if how == "reused":
                    forget_views(built.nlp)  # as a re-plan at another speed finds them: its rows' view is new
                t0 = time.perf_counter()
                problem = CyclicProblem(robot, p1) if how == "built" else built.with_params(p1)
                build = time.perf_counter() - t0
                if how == "built":  # on a problem of its own: the warm re-plan below builds its oracle
                    other = CyclicProblem(robot, p1)
                    r = other.solve(other.initial_guess(), verbose=False)
                    cold.append((r.wall_time, r.iterations))
                t0 = time.perf_counter()
                xw, lam = ws.guess(problem)
                g = time.perf_counter() - t0
                r = problem.solve(xw, verbose=False, lam_g0=lam)
                total = time.perf_counter() - t0 + build
                rows[how].append((r.wall_time, r.iterations, g, build, r.stats["t_setup"], total))
        c = [statistics.median(v) for v in zip(*cold)]
        for how, runs in rows.items():
            h = [statistics.median(v) for v in zip(*runs)]
            print(f"{name:<8s} {how:<8s} {1e3 * c[0]:6.1f} ms {c[1]:6.0f} {1e3 * h[0]:6.1f} ms {h[1]:6.0f} "
                  f"{c[0] / h[0]:6.1f}" + "".join(f" {1e3 * v:5.1f} ms" for v in h[2:]), flush=True)
        if jitter:
            its = jitter_iterations(built.with_params(p1), ws, jitter)
            print(f"{name:<8s} jitter   {jitter} guesses x (1 + 1e-13 e): iterations mean {np.mean(its):.2f}, "
                  f"median {statistics.median(its):.1f}, {min(its)}-{max(its)}", flush=True)
    if previous:
        from_previous_plans(robot, presets, previous, repeats, (what, float(factor)))


def from_previous_plans(robot, presets: list[str], k: int, repeats: int, change: tuple[str, float],
                        perturb: float = 1e-6) -> None:
    """The 'reused' re-plan of ``warm`` from k first plans of each preset: cold solves from the
    initial guess times (1 + perturb e) (seed i for the i-th; the first unperturbed), whose optima
    differ within IPOPT's tolerance, each re-planned ``repeats`` times on its own NLP (the view
    built anew, guesses times (1 + 1e-13 e)).  Prints each plan's iterations and medians [ms] of
    IPOPT and in all, then the medians over the plans: one first plan's count is a sample too
    (the static preset's re-plan took 13 to 16 iterations from six of them)."""
    from compare import replan_runs

    print(f"{'preset':<8s} {'plan':>4s} {'iterations':<24s} {'IPOPT':>9s} {'in all':>9s}")
    for name in presets:
        per = []
        for i in range(k):
            ws, p1, built = previous_plan(robot, name, problem=True, change=change, perturb=perturb if i else 0.0,
                                          seed=i)
            its, ipopt, total = zip(*replan_runs(built, ws, p1, repeats, forget_views))
            per.append((statistics.median(its), statistics.median(ipopt), statistics.median(total)))
            print(f"{name:<8s} {i:4d} {' '.join(map(str, its)):<24s} {1e3 * per[-1][1]:6.1f} ms {1e3 * per[-1][2]:6.1f} ms",
                  flush=True)
        m = [statistics.median(v) for v in zip(*per)]
        print(f"{name:<8s} {'all':>4s} median {m[0]:<17.1f} {1e3 * m[1]:6.1f} ms {1e3 * m[2]:6.1f} ms", flush=True)


def forget_views(nlp) -> None:
    """Drop the row views (``NLP.rows(..., view=True)``: a warm start's rows near their bounds,
    with their oracle views and solvers) that earlier re-plans on ``nlp`` left in its caches, so
    that a repeat of the same re-plan builds its own, as one at another speed does."""
    for shared in (nlp.shared, *(hit[1] for hit in nlp.shared.get("subsets", {}).values())):
        shared.get("views", {}).clear()


def jitter_iterations(problem, ws, n: int, seed: int = 1) -> list[int]:
    """IPOPT's iterations for ``problem`` warm-started from ``ws``'s guess with every entry times
    (1 + 1e-13 e), e standard normal, n times: on these re-plans the count moves by 2 to 7 at
    that rounding level (the adaptive barrier's choices), so one run's count is a sample."""
    x0, lam = ws.guess(problem)
    rng = np.random.default_rng(seed)
    return [problem.solve(x0 * (1 + 1e-13 * rng.standard_normal(x0.size)), verbose=False, lam_g0=lam).iterations
            for _ in range(n)]


def code_warming(presets: list[str], repeats: int) -> None:
    """Each preset's re-plan at 1.1 x its speed, warm-started from its plan (as ``warm``), and its
    cold solve, with the batch worker's code warming (``unigait.assembly.batch.warm_code``) off
    and on, interleaved in one process: IPOPT wall times, medians of ``repeats``, and the ratio."""
    from unigait.assembly.batch import warm_code

    robot = load_robot("kid13")
    print(f"kid13, {platform.machine()}, {os.cpu_count()} cores, {repeats} repeats (medians), IPOPT wall time; "
          "'off' / 'on': the worker thread idles / reads the cores' machine code while it waits")
    print(f"{'preset':<8s} {'warm off':>9s} {'warm on':>9s} {'iters':>9s} {'ratio':>6s} {'cold off':>9s} "
          f"{'cold on':>9s} {'iters':>9s} {'ratio':>6s}")
    try:
        for name in presets:
            ws, p1 = previous_plan(robot, name)
            runs = {False: [], True: []}
            for _ in range(repeats):
                for on in (False, True):
                    warm_code(on)
                    problem = CyclicProblem(robot, p1)
                    xw, lam = ws.guess(problem)
                    w = problem.solve(xw, verbose=False, lam_g0=lam)
                    c = CyclicProblem(robot, p1).solve(verbose=False)
                    runs[on].append((w.wall_time, w.iterations, c.wall_time, c.iterations))
            off, on = ([statistics.median(v) for v in zip(*runs[k])] for k in (False, True))
            print(f"{name:<8s} {1e3 * off[0]:6.1f} ms {1e3 * on[0]:6.1f} ms {off[1]:4.0f}/{on[1]:<4.0f} "
                  f"{off[0] / on[0]:6.2f} {1e3 * off[2]:6.1f} ms {1e3 * on[2]:6.1f} ms {off[3]:4.0f}/{on[3]:<4.0f} "
                  f"{off[2] / on[2]:6.2f}", flush=True)
    finally:
        warm_code(True)


def lag_runs(problem, x0: np.ndarray, lam: np.ndarray, lags: list[int], repeats: int) -> dict[int, list]:
    """``problem``'s warm re-plan from (x0, lam) with IPOPT's Hessian at every k-th iteration for
    each k in ``lags`` (``warm_hessian_every``), interleaved, from ``repeats`` guesses with every
    entry times (1 + 1e-13 e), e standard normal, each re-plan's rows' view built anew
    (``forget_views``): {k: [(SolveResult, its wall time in all [s]), ...]}.  The kind's own lag
    is restored after."""
    rng = np.random.default_rng(1)
    runs = {k: [] for k in lags}
    try:
        for _ in range(repeats):
            xj = x0 * (1 + 1e-13 * rng.standard_normal(x0.size))
            for k in runs:
                problem.warm_hessian_every = k
                forget_views(problem.nlp)
                t0 = time.perf_counter()
                r = problem.solve(xj, verbose=False, lam_g0=lam)
                runs[k].append((r, time.perf_counter() - t0))
    finally:
        del problem.warm_hessian_every  # the kind's own again
    return runs


def lagged_hessian(presets: list[str], repeats: int) -> None:
    """Each preset's re-plan at 1.1 x its speed on its first plan's NLP, warm-started from that
    plan (as ``warm``'s 'reused', the rows' view built anew each time), with IPOPT's Hessian at
    every iteration and at every ``warm_hessian_every``-th (``unigait.oracle.LaggedHessian``),
    interleaved, from ``repeats`` guesses with every entry times (1 + 1e-13 e), e standard normal
    (``jitter_iterations``: one guess's iteration count is a sample).  Iterations and Hessian
    evaluations: means; times: medians."""
    robot = load_robot("kid13")
    print(f"kid13 re-plan after speed x 1.1, {platform.machine()}, {os.cpu_count()} cores, {repeats} guesses; "
          "IPOPT wall time and the re-plan's in all (its rows' view and checks included)")
    print(f"{'preset':<8s} {'Hessian':<14s} {'iters':>6s} {'evals':>6s} {'IPOPT':>9s} {'in all':>9s} {'per iter':>9s} "
          f"{'ratio':>6s} {'cost':>12s}")
    for name in presets:
        ws, p1, built = previous_plan(robot, name, problem=True)
        problem = built.with_params(p1)
        x0, lam = ws.guess(problem)
        runs = {k: [(r.iterations, r.stats["n_hessian_evaluations"], r.wall_time, total, r.wall_time / r.iterations,
                     r.objective) for r, total in v]
                for k, v in lag_runs(problem, x0, lam, [1, problem.warm_hessian_every], repeats).items()}
        base = statistics.median(v[3] for v in runs[1])
        for k, v in runs.items():
            its, ev, wall, total, per, cost = zip(*v)
            label = "every iter" if k == 1 else f"every {k} iters"
            print(f"{name:<8s} {label:<14s} {np.mean(its):6.2f} {np.mean(ev):6.2f} {1e3 * statistics.median(wall):6.1f} ms "
                  f"{1e3 * statistics.median(total):6.1f} ms {1e3 * statistics.median(per):6.2f} ms "
                  f"{base / statistics.median(total):6.2f} {statistics.median(cost):12.6f}", flush=True)


#: Warm re-plans of ``replans``: (preset, the first plan's speed [m/s], the re-plan's speed factor).
#: The presets' own first, then speeds around them; most of the others take two screening rounds.
REPLANS = (("dynamic", 0.4, 1.1), ("static", 0.15, 1.1),
           ("dynamic", 0.3, 1.1), ("dynamic", 0.3, 0.9), ("dynamic", 0.35, 1.1), ("dynamic", 0.35, 0.9),
           ("dynamic", 0.45, 1.1), ("dynamic", 0.45, 0.9), ("dynamic", 0.5, 1.1), ("dynamic", 0.5, 0.9),
           ("static", 0.12, 1.1), ("static", 0.18, 1.1), ("static", 0.18, 0.9),
           ("dynamic", 0.52, 1.1), ("dynamic", 0.48, 1.1), ("dynamic", 0.4, 0.9))


def replans(repeats: int, lags: list[int] | None = None) -> None:
    """The warm cyclic re-plans of ``REPLANS``, each from a cold plan at its first speed, on that
    plan's NLP (its rows' view built anew each time), from ``repeats`` guesses with every entry
    times (1 + 1e-13 e), e standard normal; with ``lags``, IPOPT's Hessian at every lag-th
    iteration (``warm_hessian_every``) for each, interleaved.  Iterations and screening rounds:
    means; times: medians; the sums of the medians last (a measure over speeds, where the
    presets' re-plans alone can mislead)."""
    lags = lags or [CyclicProblem.warm_hessian_every]
    robot = load_robot("kid13")
    print(f"kid13 warm re-plans, {platform.machine()}, {os.cpu_count()} cores, {repeats} guesses each; per "
          "Hessian lag: iterations (mean), screening rounds (mean), IPOPT and in all (medians)")
    print(f"{'preset':<8s} {'speed [m/s]':>14s}" + "".join(f" | lag {k}: {'iters':>6s} {'rounds':>6s} {'IPOPT':>9s} "
                                                      f"{'in all':>9s}" for k in lags))
    sums = {k: [0.0, 0.0] for k in lags}
    given_up = {k: 0 for k in lags}
    for name, v0, factor in REPLANS:
        ws, p1, built = previous_plan(robot, name, problem=True, change=("speed", factor), base={"speed": v0})
        problem = built.with_params(p1)
        x0, lam = ws.guess(problem)
        runs = {}
        for k, v in lag_runs(problem, x0, lam, lags, repeats).items():
            runs[k] = [(r.iterations, r.stats.get("screen", {}).get("rounds", 1), r.wall_time, total) for r, total in v]
            given_up[k] += sum("warm_fallback" in r.stats for r, _ in v)
        line = f"{name:<8s} {v0:6.3f} -> {p1.speed:5.3f}"
        for k, v in runs.items():
            its, rounds, wall, total = zip(*v)
            w, t = statistics.median(wall), statistics.median(total)
            sums[k][0] += w
            sums[k][1] += t
            line += f" | lag {k}: {np.mean(its):6.2f} {np.mean(rounds):6.2f} {1e3 * w:6.1f} ms {1e3 * t:6.1f} ms"
        print(line, flush=True)
    print(f"{'sums':<23s}" + "".join(f" | lag {k}: {'':13s} {1e3 * w:6.0f} ms {1e3 * t:6.0f} ms"
                                     for k, (w, t) in sums.items()))
    print("warm starts given up (a cold solve after): " + ", ".join(f"lag {k}: {n}" for k, n in given_up.items()))


#: ``replan_sequence``'s re-plans, one after another from one dynamic plan at 0.5 m/s [m/s].
SEQUENCE = (0.53, 0.54, 0.55, 0.56, 0.57, 0.58, 0.47, 0.46, 0.45)


def replan_sequence(repeats: int) -> None:
    """Re-plans of the dynamic preset at each speed of ``SEQUENCE``, one after another on the NLP of
    one cold plan at 0.5 m/s, each warm-started from that plan: what a process re-planning online
    pays, its caches (the rows' oracles of the screening rounds, the views) as the earlier
    re-plans left them.  ``repeats`` such sequences, each on an NLP of its own; medians."""
    from unigait.gait.params import make_params as params_of

    robot = load_robot("kid13")
    rows = []
    for _ in range(repeats):
        ws, _, built = previous_plan(robot, "dynamic", problem=True, change=("speed", 1.0), base={"speed": 0.5})
        seq = []
        for v in SEQUENCE:
            t0 = time.perf_counter()
            problem = built.with_params(params_of("dynamic", overrides={"speed": v}))
            x0, lam = ws.guess(problem)
            r = problem.solve(x0, verbose=False, lam_g0=lam)
            seq.append((time.perf_counter() - t0, r.wall_time, r.iterations, r.stats.get("screen", {}).get("rounds", 1)))
        rows.append(seq)
    print(f"kid13 dynamic re-plans one after another from one plan at 0.5 m/s, {platform.machine()}, "
          f"{os.cpu_count()} cores, {repeats} sequences (medians)")
    print(f"{'speed':>6s} {'in all':>9s} {'IPOPT':>9s} {'iters':>6s} {'rounds':>6s}")
    for i, v in enumerate(SEQUENCE):
        tot, wall, its, rounds = (statistics.median(seq[i][k] for seq in rows) for k in range(4))
        print(f"{v:6.2f} {1e3 * tot:6.1f} ms {1e3 * wall:6.1f} ms {its:6.0f} {rounds:6.0f}", flush=True)
    print(f"{'sum':>6s} {statistics.median(sum(x[0] for x in seq) for seq in rows):7.3f} s "
          f"{statistics.median(sum(x[1] for x in seq) for seq in rows):7.3f} s")


def warm_walks(steps: list[int], repeats: int) -> None:
    """The paper-walk of N cyclic steps planned (cold), then re-planned at 1.1 x its speed:
    warm-started from the first plan (every piece: ``unigait.warm.pieces_from_dir``) against
    cold, side by side (start and stop gaits in parallel where the machine can), medians of
    ``repeats``.  'plan': building and solving the pieces (wall clock); 'total': with writing
    and verifying."""
    import tempfile
    from pathlib import Path

    from unigait.gait.params import WalkParams
    from unigait.verify import verify_plan
    from unigait.walk import plan_walk

    robot = load_robot("kid13")
    print(f"kid13 paper-walk re-plan after +10 % speed, {platform.machine()}, {os.cpu_count()} cores, "
          f"{repeats} repeats (medians); iterations: start / cyclic / stop")
    print(f"{'N':>4s} {'cold plan':>10s} {'total':>8s} {'iterations':>12s} {'warm plan':>10s} {'total':>8s} "
          f"{'iterations':>12s} {'ratio':>6s} {'verify':>7s}")

    def run(p, out, warm_start=None):
        t0 = time.perf_counter()
        res = plan_walk(robot, p, out, verbose=False, verify_fn=verify_plan, warm_start=warm_start)
        total = time.perf_counter() - t0
        meta = json.loads((out / "plan.json").read_text())
        its = meta["solver"]["pieces"]
        return (meta["gait"]["planning_wall_time_s"], total, its["start"]["iterations"], its["c1"]["iterations"],
                its["stop"]["iterations"], res.verification["pass"])

    for n in steps:
        p0 = make_params("paper-walk", model=WalkParams, overrides={"steps": n})
        p1 = make_params("paper-walk", model=WalkParams, overrides={"steps": n, "speed": 1.1 * p0.speed})
        with tempfile.TemporaryDirectory() as tmp:
            run(p0, Path(tmp) / "p0")
            cold, hot = [], []
            for k in range(repeats):
                cold.append(run(p1, Path(tmp) / f"cold{k}"))
                hot.append(run(p1, Path(tmp) / f"warm{k}", Path(tmp) / "p0"))
        c = [statistics.median(v) for v in zip(*cold)]
        h = [statistics.median(v) for v in zip(*hot)]
        ok = all(r[-1] for r in cold + hot)
        print(f"{n:4d} {c[0]:8.1f} s {c[1]:6.1f} s {c[2]:4.0f}/{c[3]:3.0f}/{c[4]:3.0f} {h[0]:8.1f} s {h[1]:6.1f} s "
              f"{h[2]:4.0f}/{h[3]:3.0f}/{h[4]:3.0f} {c[0] / h[0]:6.1f} {'passed' if ok else 'FAILED':>7s}", flush=True)


#: Re-plans a warm start has to help on: (problem, preset, change).  A change of "speed" is a
#: factor on the preset's speed; {} re-plans the same problem.  Walks have 2 cyclic steps.
WARM_GRID = [("cyclic", "dynamic", {"speed": 1.1}), ("cyclic", "static", {"speed": 1.1}),
             ("cyclic", "dynamic", {}), ("cyclic", "static", {}),
             ("walk", "paper-walk", {"speed": 1.1}), ("walk", "paper-walk", {"step_height": 0.035}),
             ("walk", "dynamic", {"speed": 1.1}), ("walk", "dynamic", {"speed": 0.9}),
             ("walk", "dynamic", {"step_height": 0.035}), ("walk", "dynamic", {"step_length": 0.18})]


def warm_grid(option_sets: list[dict] | None = None) -> None:
    """Each WARM_GRID re-plan from a cold plan of the preset, warm-started with unigait's options
    and, side by side, without ``WARM_INFEASIBLE_IPOPT`` (the slack push kept at
    ``WARM_IPOPT``'s) or, given ``option_sets``, with each set over ``WARM_IPOPT``: iterations
    per piece (start / cyclic / stop for walks), their sum, and whether every plan passed the
    verifier."""
    import tempfile
    from pathlib import Path

    import unigait.warm as W
    from unigait.gait.params import WalkParams
    from unigait.plan import plan
    from unigait.verify import verify_plan
    from unigait.walk import plan_walk

    robot = load_robot("kid13")
    # each column: (label, WARM_IPOPT, WARM_INFEASIBLE_IPOPT) while its re-plan runs
    base_warm, base_push = dict(W.WARM_IPOPT), dict(W.WARM_INFEASIBLE_IPOPT)
    columns = [("unigait", base_warm, base_push)]
    if option_sets:
        columns += [(f"[{i}]", {**base_warm, **o}, base_push) for i, o in enumerate(option_sets, 1)]
    else:
        columns.append(("without", base_warm, {}))
    print(f"kid13 warm re-plans, {platform.machine()}; iterations (walks: start/cyclic/stop)")
    for label, o in zip((c[0] for c in columns[1:]), option_sets or []):
        print(f"  {label} {json.dumps(o)} over unigait.warm.WARM_IPOPT")
    print(f"{'problem':<10s} {'preset':<11s} {'change':<22s}" + "".join(f" {c[0]:>12s}" for c in columns)
          + f" {'verify':>7s}")

    def replan(kind, p, out, base):
        if kind == "cyclic":
            res = plan(robot, CyclicProblem(robot, p), out, verbose=False, verify_fn=verify_plan, warm_start=base,
                       gait={"kind": "cyclic", "parameters": p.model_dump()})
            return [res.result.iterations], res.verification["pass"]
        res = plan_walk(robot, p, out, verbose=False, verify_fn=verify_plan, warm_start=base)
        its = json.loads((out / "plan.json").read_text())["solver"]["pieces"]
        return [its[k]["iterations"] for k in ("start", "c1", "stop")], res.verification["pass"]

    def use(warm: dict, push: dict) -> None:
        for target, value in ((W.WARM_IPOPT, warm), (W.WARM_INFEASIBLE_IPOPT, push)):
            target.clear()
            target.update(value)

    totals = [0] * len(columns)
    for kind, preset, change in WARM_GRID:
        model = {} if kind == "cyclic" else {"model": WalkParams}
        steps = {} if kind == "cyclic" else {"steps": 2}
        p0 = make_params(preset, overrides=steps, **model)
        ch = {k: v * p0.speed if k == "speed" else v for k, v in change.items()}
        p1 = make_params(preset, overrides={**steps, **ch}, **model)
        with tempfile.TemporaryDirectory() as tmp:
            base = Path(tmp) / "p0"
            if kind == "cyclic":
                plan(robot, CyclicProblem(robot, p0), base, verbose=False,
                     gait={"kind": "cyclic", "preset": preset, "parameters": p0.model_dump()})
            else:
                plan_walk(robot, p0, base, verbose=False)
            rows = []
            for k, (_, warm, push) in enumerate(columns):
                use(warm, push)
                try:
                    rows.append(replan(kind, p1, Path(tmp) / f"w{k}", base))
                finally:
                    use(base_warm, base_push)
        for t, (its, _) in enumerate(rows):
            totals[t] += sum(its)
        fmt = ["/".join(str(i) for i in its) + (f" ={sum(its)}" if len(its) > 1 else "") for its, _ in rows]
        ok = all(v for _, v in rows)
        print(f"{kind:<10s} {preset:<11s} {json.dumps(change):<22s}" + "".join(f" {f:>12s}" for f in fmt)
              + f" {'passed' if ok else 'FAILED':>7s}", flush=True)
    print(f"{'all':<45s}" + "".join(f" {n:>12d}" for n in totals))


def walks(steps: list[int], repeats: int) -> None:
    """Whole walks of N cyclic steps (solve the pieces, write and verify the plan directory) and
    the kick: wall times against N, medians of ``repeats``, the modes alternating in each round."""
    import tempfile
    from pathlib import Path

    from unigait.gait.params import KickParams, WalkParams
    from unigait.plan import plan
    from unigait.problem.kick import KickProblem
    from unigait.verify import verify_plan
    from unigait.parallel import can_fork
    from unigait.walk import plan_walk

    robot = load_robot("kid13")
    mumps = {"linear_solver": "mumps"}
    modes = [("serial", False, None)] + ([("parallel", True, None), ("par MUMPS", True, mumps)] if can_fork() else
                                          [("MUMPS", False, mumps)])
    print(f"kid13 paper-walk, {platform.machine()}, {os.cpu_count()} cores, medians of {repeats}; 'plan': building "
          "and solving the pieces (wall clock), 'IPOPT sum': the pieces' IPOPT times added up; 'parallel': the start "
          "gait built beside the cyclic step and solved beside the stop gait (unigait.parallel); 'MUMPS': IPOPT's "
          "MUMPS instead of unigait's condensed KKT solver (unigait.linsol)")
    print(f"{'N':>4s} {'mode':>9s} {'plan':>8s} {'IPOPT sum':>10s} {'write+verify':>12s} {'total':>8s} "
          f"{'per step':>9s} {'verify':>7s}")
    for n in steps:
        p = make_params("paper-walk", model=WalkParams, overrides={"steps": n})
        runs = {mode: [] for mode, _, _ in modes}
        for _ in range(repeats):
            for mode, parallel, ipopt in modes:
                with tempfile.TemporaryDirectory() as tmp:
                    t0 = time.perf_counter()
                    res = plan_walk(robot, p, Path(tmp) / "walk", verbose=False, verify_fn=verify_plan,
                                    parallel=parallel, ipopt=ipopt)
                    total = time.perf_counter() - t0
                    meta = json.loads((res.out / "plan.json").read_text())
                runs[mode].append((meta["gait"]["planning_wall_time_s"],
                                   sum(v["wall_time_s"] for v in meta["solver"]["pieces"].values()), total,
                                   res.verification["pass"]))
        for mode, _, _ in modes:
            plan_s, ipopt_s, total = (statistics.median(r[k] for r in runs[mode]) for k in range(3))
            ok = all(r[3] for r in runs[mode])
            print(f"{n:4d} {mode:>9s} {plan_s:6.2f} s {ipopt_s:8.2f} s {total - plan_s:10.2f} s {total:6.2f} s "
                  f"{total / (n + 4):7.2f} s {'passed' if ok else 'FAILED':>7s}", flush=True)
    p = make_params("paper-kick", model=KickParams)
    for label, ipopt in (("condensed", None), ("MUMPS", mumps)):
        times, status = [], ""
        for _ in range(repeats):
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.perf_counter()
                try:
                    res = plan(robot, KickProblem(robot, p), Path(tmp) / "kick", verbose=False, ipopt=ipopt,
                               gait={"kind": "kick", "preset": "paper-kick", "parameters": p.model_dump()},
                               verify_fn=verify_plan)
                    status = f"{res.result.iterations} iterations, IPOPT {res.result.wall_time:.1f} s, verify passed"
                except Exception as exc:  # a failed solve or verification: say so, with its time
                    status = type(exc).__name__
                times.append(time.perf_counter() - t0)
        print(f"kick ({label}) {statistics.median(times):6.2f} s, median of {repeats}  (last: {status})", flush=True)


if __name__ == "__main__":
    main()
