"""Set-up and solve wall times of the cyclic presets with the structured oracle (default) and,
with --old, with CasADi deriving the expanded NLP, side by side.

    .venv/bin/python benchmarks/oracle.py [--presets static dynamic] [--old]

Columns: problem build, solver set-up (oracle: load the cached compiled cores and derive the
light rows; old: CasADi's Jacobian and Hessian of the whole expanded graph), IPOPT wall time,
iterations, time per iteration, and the share of IPOPT's time in function evaluations (the rest
is the linear solver and IPOPT itself).  The first oracle run on a machine compiles the cores
(minutes, once per robot; cached in $UNIGAIT_CACHE).  One run each: not a timed test.
"""

from __future__ import annotations

import argparse
import time

from unigait.gait.params import make_params
from unigait.problem.cyclic import CyclicProblem
from unigait.robot import load_robot
from unigait.solve import solve


def run(robot, preset: str, oracle: bool) -> dict:
    t0 = time.perf_counter()
    problem = CyclicProblem(robot, make_params(preset), lifted=oracle)
    build = time.perf_counter() - t0
    res = solve(problem.nlp, problem.initial_guess(), verbose=False, oracle=oracle)
    fun = sum(v for k, v in res.stats.items() if k.startswith("t_wall_nlp_"))
    return {"build": build, "setup": res.stats["t_setup"], "solve": res.wall_time, "iters": res.iterations,
            "fun_share": fun / max(res.wall_time, 1e-12), "objective": res.objective}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--presets", nargs="+", default=["static", "dynamic"])
    ap.add_argument("--old", action="store_true", help="also solve without the oracle (slow)")
    args = ap.parse_args()
    robot = load_robot("kid13")
    print(f"{'preset':<8s} {'path':<7s} {'build':>6s} {'setup':>7s} {'solve':>7s} {'iters':>5s} "
          f"{'s/iter':>7s} {'fun':>5s} {'objective':>11s}")
    for preset in args.presets:
        for oracle in [True] + [False] * args.old:
            r = run(robot, preset, oracle)
            print(f"{preset:<8s} {'oracle' if oracle else 'old':<7s} {r['build']:6.2f} {r['setup']:7.2f} "
                  f"{r['solve']:7.2f} {r['iters']:5d} {r['solve'] / max(r['iters'], 1):7.3f} "
                  f"{100 * r['fun_share']:4.0f}% {r['objective']:11.6f}")


if __name__ == "__main__":
    main()
