"""This checkout's warm re-plans against another commit's, in processes alternated round by round.

    .venv/bin/python benchmarks/compare.py --against REV [--rounds 5] [--guesses 8] [--presets dynamic static]

The shared machine's speed moves by up to 2x within minutes, by more than most changes: two
runs a minute apart do not compare.  This runs the same re-plans (each preset's warm re-plan
after +10 % speed, on the first plan's NLP, its rows' view built anew each time, from guesses
perturbed by (1 + 1e-13 e), as ``benchmarks/solve.py --warm``) in a process of this checkout,
then in one of REV's (a git worktree, removed at the end), ``rounds`` times, and prints each
side's medians and the medians of the rounds' ratios (this / REV): IPOPT's wall time, the
re-plan in all, and the time outside IPOPT.  The first guess of each process is left out (its
caches are cold).  Both sides use this checkout's venv; each builds and caches its own
compiled libraries (unigait's cache keys them by their sources).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def child(tree: Path, presets: list[str], guesses: int) -> None:
    """Run the re-plans of ``tree``'s unigait and print one JSON line of their times [s]."""
    sys.path[:0] = [str(tree / "src"), str(tree / "benchmarks")]
    import unigait

    if not Path(unigait.__file__).resolve().is_relative_to(tree.resolve()):
        raise SystemExit(f"imported {unigait.__file__}, not {tree}'s unigait")
    import numpy as np
    from solve import forget_views, load_robot, previous_plan

    robot = load_robot("kid13")
    out = {}
    for name in presets:
        ws, p1, built = previous_plan(robot, name, problem=True)
        its, ipopt, total = zip(*replan_runs(built, ws, p1, guesses, forget_views))
        out[name] = {"iterations": float(np.mean(its)), "ipopt": statistics.median(ipopt),
                     "in_all": statistics.median(total), "outside": statistics.median(t - w for w, t in zip(ipopt, total))}
    print(json.dumps(out), flush=True)


def replan_runs(built, ws, p1, n: int, forget_views) -> list[tuple[int, float, float]]:
    """(iterations, IPOPT's wall time [s], the re-plan in all [s]) of n warm re-plans of ``built``'s
    NLP at the parameters p1 from ``ws``'s guess times (1 + 1e-13 e) (seed 0), each with its rows'
    view built anew (``forget_views``), after one more that is left out (its caches cold).  Here,
    not in solve.py, so that both sides of a comparison time the same loop (``child`` imports the
    other tree's solve.py, which may predate it); solve.py's ``--previous`` uses it too."""
    import numpy as np

    rng, runs = np.random.default_rng(0), []
    for _ in range(n + 1):
        forget_views(built.nlp)
        t0 = time.perf_counter()
        problem = built.with_params(p1)
        x0, lam = ws.guess(problem)
        r = problem.solve(x0 * (1 + 1e-13 * rng.standard_normal(x0.size)), verbose=False, lam_g0=lam)
        runs.append((r.iterations, r.wall_time, time.perf_counter() - t0))
    return runs[1:]


def run_side(tree: Path, presets: list[str], guesses: int) -> dict:
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", str(tree), "--guesses", str(guesses),
           "--presets", *presets]
    done = subprocess.run(cmd, check=True, capture_output=True, text=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--against", metavar="REV", help="the commit to compare with")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--guesses", type=int, default=8)
    ap.add_argument("--presets", nargs="+", default=["dynamic", "static"])
    ap.add_argument("--child", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        return child(args.child, args.presets, args.guesses)
    if not args.against:
        ap.error("--against REV is needed")
    rev = subprocess.run(["git", "rev-parse", "--short", args.against], cwd=ROOT, check=True, capture_output=True,
                         text=True).stdout.strip()
    with tempfile.TemporaryDirectory() as tmp:
        other = Path(tmp) / "tree"
        subprocess.run(["git", "worktree", "add", "--detach", "-q", str(other), rev], cwd=ROOT, check=True)
        try:
            runs = {"this": [], rev: []}
            for k in range(args.rounds):
                for side, tree in (("this", ROOT), (rev, other)):
                    runs[side].append(run_side(tree, args.presets, args.guesses))
                print(f"round {k + 1}/{args.rounds}: " + "; ".join(
                    f"{side} " + " ".join(f"{p} {1e3 * r[-1][p]['in_all']:.1f} ms" for p in args.presets)
                    for side, r in runs.items()), flush=True)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(other)], cwd=ROOT, check=False)
    print(f"\nkid13 warm re-plans after +10 % speed, {args.rounds} alternated rounds of {args.guesses} guesses "
          f"(medians); this checkout against {rev}")
    print(f"{'preset':<8s} {'measure':<8s} {'this':>9s} {rev:>9s} {'ratio':>6s} {'range':>11s}  iterations")
    for p in args.presets:
        for key in ("ipopt", "in_all", "outside"):
            a = [r[p][key] for r in runs["this"]]
            b = [r[p][key] for r in runs[rev]]
            ratios = [x / y for x, y in zip(a, b)]
            its = f"{statistics.mean(r[p]['iterations'] for r in runs['this']):.2f} / " \
                  f"{statistics.mean(r[p]['iterations'] for r in runs[rev]):.2f}" if key == "ipopt" else ""
            print(f"{p:<8s} {key:<8s} {1e3 * statistics.median(a):6.1f} ms {1e3 * statistics.median(b):6.1f} ms "
                  f"{statistics.median(ratios):6.2f} {min(ratios):5.2f}-{max(ratios):4.2f}  {its}")


if __name__ == "__main__":
    main()
