"""Cold solves of the cyclic presets, and the same problems solved the paper's way (SQP with
finite-difference gradients, SciPy SLSQP), side by side in one run.

    .venv/bin/python benchmarks/solve.py [--presets static dynamic] [--repeats 5] [--fd-limit 600]

For each preset: problem build + IPOPT set-up time (CasADi derives the exact Hessian), IPOPT wall
time, iterations and time per iteration (medians over the repeats), and IPOPT's own split between
function evaluations and the rest (linear solver and IPOPT's internals).  The finite-difference SQP
runs once per preset with a wall-clock limit; if it stops at the limit, the ratio is a lower bound
and is printed with '>'.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import casadi as ca
import numpy as np
from scipy.optimize import minimize

from unigait.gait.params import make_params
from unigait.problem.cyclic import CyclicProblem
from unigait.robot import load_robot
from unigait.solve import DEFAULT_IPOPT


def ipopt_run(problem, x0) -> dict:
    nlp = problem.nlp
    t0 = time.perf_counter()
    opts = dict(DEFAULT_IPOPT, print_level=0, sb="yes")
    S = ca.nlpsol("bench", "ipopt", {"x": nlp.x, "f": nlp.f, "g": nlp.g},
                  {"ipopt": opts, "print_time": False, "expand": True})
    t1 = time.perf_counter()
    S(x0=x0, lbg=nlp.lbg, ubg=nlp.ubg)
    t2 = time.perf_counter()
    st = S.stats()
    fun = sum(v for k, v in st.items() if k.startswith("t_wall_nlp_"))
    return {"setup": t1 - t0, "solve": t2 - t1, "iters": st["iter_count"], "status": st["return_status"],
            "fun_share": fun / max(t2 - t1, 1e-12)}


def fd_sqp_run(problem, x0, limit: float) -> dict:
    """SLSQP with 2-point finite-difference gradients of the cost and every constraint."""
    nlp = problem.nlp
    f = ca.Function("f", [nlp.x], [nlp.f], {"jit": False}).expand()
    g = ca.Function("g", [nlp.x], [nlp.g]).expand()
    lbg, ubg = nlp.lbg, nlp.ubg
    eq = np.isclose(lbg, ubg)
    lo = ~eq & np.isfinite(lbg)
    hi = ~eq & np.isfinite(ubg)
    gv = lambda x: np.array(g(x)).ravel()
    cons = [{"type": "eq", "fun": lambda x: (gv(x) - lbg)[eq]},
            {"type": "ineq", "fun": lambda x: np.concatenate([(gv(x) - lbg)[lo], (ubg - gv(x))[hi]])}]
    t0 = time.perf_counter()
    state = {"iters": 0}

    class Stop(Exception):
        pass

    def cb(_x):
        state["iters"] += 1
        if time.perf_counter() - t0 > limit:
            raise Stop

    try:
        r = minimize(lambda x: float(f(x)), x0, method="SLSQP", constraints=cons, callback=cb,
                     options={"maxiter": 10000, "ftol": 1e-8})
        status, done = r.message, bool(r.success)
    except Stop:
        status, done = f"stopped at the {limit:.0f} s limit", False
    return {"solve": time.perf_counter() - t0, "iters": state["iters"], "status": status, "done": done}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", nargs="+", default=["static", "dynamic"])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--fd-limit", type=float, default=600.0, help="wall-clock limit of each FD-SQP run [s]")
    ap.add_argument("--set", nargs="*", default=[], help="parameter overrides name=value for every preset")
    args = ap.parse_args()
    robot = load_robot("kid13")
    over = {k: float(v) if "." in v else int(v) for k, v in (s.split("=") for s in args.set)}
    print(f"kid13 cyclic step, {platform.machine()}, {args.repeats} repeats (medians)")
    print(f"{'preset':<8s} {'build+setup':>11s} {'IPOPT':>8s} {'iters':>6s} {'s/iter':>8s} {'f-eval share':>12s}"
          f" {'FD-SQP':>10s} {'FD iters':>8s} {'ratio':>8s}")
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
            runs.append(r)
        med = {k: statistics.median([r[k] for r in runs]) for k in ("setup", "solve", "iters", "fun_share")}
        fd = fd_sqp_run(problem, x0, args.fd_limit)
        ratio = fd["solve"] / med["solve"]
        print(f"{name:<8s} {med['setup']:9.2f} s {med['solve']:6.2f} s {med['iters']:6.0f} "
              f"{med['solve'] / med['iters']:8.3f} {med['fun_share']:11.0%} {fd['solve']:8.1f} s "
              f"{fd['iters']:8d} {'>' if not fd['done'] else ' '}{ratio:7.1f}")
        print(f"         IPOPT: {runs[0]['status']};  FD-SQP: {fd['status']}")


if __name__ == "__main__":
    main()
