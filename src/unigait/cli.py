"""The ``unigait`` command line."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from unigait import __version__
from unigait.errors import UnigaitError


def _robot_show(args: argparse.Namespace) -> int:
    from unigait.robot import load_robot
    from unigait.robot.summary import robot_summary

    print(robot_summary(load_robot(args.robot)))
    return 0


def _obstacle(text: str | None) -> dict:
    from unigait.errors import ParameterError

    if not text:
        return {}
    try:
        x, h, d = (float(v) for v in text.split(","))
    except ValueError:
        raise ParameterError(f"--obstacle {text!r}: expected X,HEIGHT,DEPTH in metres, e.g. --obstacle 0.02,0.03,0.04") from None
    return {"obstacle_x": x, "obstacle_height": h, "obstacle_depth": d}


def _overrides(items: list[str], obstacle: str | None = None) -> dict:
    from unigait.errors import ParameterError
    from unigait.gait.params import parse_value

    out = {}
    for item in items or []:
        if "=" not in item:
            raise ParameterError(f"--set {item!r}: expected name=value, e.g. --set speed=0.3")
        k, v = item.split("=", 1)
        out[k.strip()] = parse_value(v.strip())
    out.update(_obstacle(obstacle))
    return out


#: exit status of ``unigait plan`` when the plan is written and verified but its report failed
REPORT_FAILED = 3
PLAN_EXIT = ("exit status: 0 plan (and report) written; 2 error, no plan written (bad input, no convergence, "
             f"verification failed); {REPORT_FAILED} the plan is written and verified but its report failed "
             "(retry with `unigait report DIR`)")


def _planned(res, args: argparse.Namespace, *, brief: bool = False) -> int:
    """Print a verified plan's verification table and summary (``brief``: one line), then write
    its report (unless --no-report).  The plan is complete before the report starts; if the
    report fails, the plan stays (it is valid), no report.html is left half-written, and the exit
    status is REPORT_FAILED with a warning that says so and how to retry."""
    from unigait.verify import format_report

    if brief:
        checks = res.verification["checks"]
        print(f"plan written to {res.out}/: {res.result.iterations} iterations, cost {res.result.objective:.4f}, "
              f"verified ({sum(c['pass'] for c in checks)} of {len(checks)} checks passed)", flush=True)
    else:
        print(format_report(res.verification))
        print(res.summary)
        print(f"plan written to {res.out}/", flush=True)
    if getattr(args, "no_report", False):
        return 0
    from unigait.report.html import write_report

    try:
        out = write_report([res.out], animation=not args.no_animation)
    except Exception as exc:  # noqa: BLE001  (any failure of the report: the plan itself is fine)
        print(f"unigait: warning: the plan in {res.out}/ is complete and verified, but its report failed "
              f"({type(exc).__name__}: {exc}); no report.html was written. Retry with "
              f"`unigait report {res.out}`.", file=sys.stderr)
        return REPORT_FAILED
    print(f"report written to {out}")
    return 0


def _sweep_values(text: str) -> tuple[str, list]:
    """``--sweep NAME=V1,V2,...``: (NAME, [V1, V2, ...])."""
    from unigait.errors import ParameterError
    from unigait.gait.params import parse_value

    name, sep, values = text.partition("=")
    items = [v.strip() for v in values.split(",") if v.strip()]
    if not sep or not name.strip() or not items:
        raise ParameterError(f"--sweep {text!r}: expected name=v1,v2,..., e.g. --sweep speed=0.3,0.35,0.4")
    return name.strip(), [parse_value(v) for v in items]


def _plan_sweep(args: argparse.Namespace, kind: str) -> int:
    """Plan the gait ``kind`` ("cyclic" or "kick") at each value of ``--sweep NAME=V1,V2,...``
    into OUT/NAME_V: every plan after the first warm-started from the one before (continuation),
    on the first one's NLP where only its time scale or its rows' values change
    (``GaitProblem.with_params``).  Every value is checked before the first solve; a plan that
    fails stops the sweep with the plans before it written."""
    import time

    from unigait.gait.params import CyclicParams, KickParams, make_params
    from unigait.plan import plan
    from unigait.problem.cyclic import CyclicProblem
    from unigait.problem.kick import KickProblem
    from unigait.robot import load_robot
    from unigait.verify import verify_plan

    Problem, model = {"cyclic": (CyclicProblem, CyclicParams), "kick": (KickProblem, KickParams)}[kind]
    name, values = _sweep_values(args.sweep)
    base = _overrides(args.set, args.obstacle)
    family = [make_params(args.preset, gait_file=args.gait, overrides={**base, name: v}, model=model) for v in values]
    robot = load_robot(args.robot)
    what = "cyclic steps" if kind == "cyclic" else "kicks"
    print(f"planning {len(values)} {what} of {robot.name}, {name} = {', '.join(map(str, values))}", flush=True)
    ipopt, problem, previous, rows, status = _ipopt(args), None, args.warm_start, [], 0
    for value, params in zip(values, family):
        out = Path(args.out) / f"{name}_{value}"
        t0 = time.perf_counter()
        problem = Problem(robot, params) if problem is None else problem.with_params(params)
        same = problem.built is not problem
        gait = {"kind": kind, "preset": args.preset, "parameters": params.model_dump(),
                "sweep": {"parameter": name, "value": value, "same_nlp": same}}
        try:
            res = plan(robot, problem, out, verbose=not args.quiet, verify_fn=verify_plan, ipopt=ipopt, gait=gait,
                       warm_start=previous)
        except UnigaitError as exc:
            done = f"; the {len(rows)} plans before it are written (above)" if rows else ""
            if rows:
                _sweep_table(name, rows)
            raise UnigaitError(f"--sweep {name} = {value}: {exc}{done}") from exc
        wall = time.perf_counter() - t0
        r = res.result
        rows.append((value, r.iterations, r.wall_time, wall, r.objective, res.verification["pass"], same, out))
        status = max(status, _planned(res, args, brief=True))
        previous = out
    _sweep_table(name, rows)
    return status


def _sweep_table(name: str, rows: list[tuple]) -> None:
    """The sweep's plans so far, a line each (``_plan_sweep``)."""
    print(f"\n{name:>12s} {'iterations':>10s} {'IPOPT':>9s} {'in all':>9s} {'cost':>10s}  verified  same NLP  plan")
    for value, its, ipopt_s, wall, cost, ok, same, out in rows:
        print(f"{value!s:>12s} {its:10d} {ipopt_s:7.3f} s {wall:7.3f} s {cost:10.4f}  {'yes' if ok else 'no':>8s}  "
              f"{'yes' if same else 'no':>7s}  {out}/")
    print("('in all': building or re-using the problem, the warm start, IPOPT, writing and verifying the plan; "
          "the report after it)", flush=True)


def _plan_cyclic(args: argparse.Namespace) -> int:
    from unigait.gait.params import make_params
    from unigait.robot import load_robot

    if args.sweep:
        return _plan_sweep(args, "cyclic")
    params = make_params(args.preset, gait_file=args.gait, overrides=_overrides(args.set, args.obstacle))
    robot = load_robot(args.robot)

    from unigait.plan import plan
    from unigait.problem.cyclic import CyclicProblem
    from unigait.verify import verify_plan

    print(f"planning a cyclic step of {robot.name}: {params.speed} m/s, step {params.step_length} m, "
          f"{params.period:.3f} s", flush=True)
    problem = CyclicProblem(robot, params)
    if args.verbose:
        print(problem.nlp.describe())
    ipopt = _ipopt(args)
    res = plan(robot, problem, Path(args.out), verbose=not args.quiet, verify_fn=verify_plan, ipopt=ipopt,
               gait={"kind": "cyclic", "preset": args.preset, "parameters": params.model_dump()},
               warm_start=args.warm_start)
    return _planned(res, args)


def _ipopt(args: argparse.Namespace) -> dict | None:
    """IPOPT options from the command line (--max-iter, --linear-solver), None for the defaults."""
    out = {"max_iter": args.max_iter} if args.max_iter else {}
    if args.linear_solver:
        out["linear_solver"] = args.linear_solver
    return out or None


def _plan_sequence(args: argparse.Namespace) -> int:
    from unigait.gait.params import WalkParams, make_params
    from unigait.robot import load_robot
    from unigait.verify import verify_plan
    from unigait.walk import plan_walk

    over = _overrides(args.set, args.obstacle)
    if getattr(args, "steps", None) is not None:
        over["steps"] = args.steps
    params = make_params(args.preset, gait_file=args.gait, overrides=over, model=WalkParams)
    robot = load_robot(args.robot)
    what = {"walk": f"a walk of {params.steps} cyclic steps", "start": "a start gait", "stop": "a stop gait"}
    print(f"planning {what[args.gait_kind]} of {robot.name}: {params.speed} m/s, cyclic step {params.step_length} m",
          flush=True)
    ipopt = _ipopt(args)
    return _planned(plan_walk(robot, params, Path(args.out), kind=args.gait_kind, verbose=not args.quiet,
                              verify_fn=verify_plan, ipopt=ipopt, preset=args.preset, warm_start=args.warm_start),
                    args)


def _plan_kick(args: argparse.Namespace) -> int:
    from unigait.gait.params import KickParams, make_params
    from unigait.plan import plan
    from unigait.problem.kick import KickProblem
    from unigait.robot import load_robot
    from unigait.verify import verify_plan

    if args.sweep:
        return _plan_sweep(args, "kick")
    params = make_params(args.preset, gait_file=args.gait, overrides=_overrides(args.set, args.obstacle), model=KickParams)
    robot = load_robot(args.robot)
    print(f"planning a kick of {robot.name}: ball at ({params.ball_x}, {params.ball_y}) m, {params.kick_speed} m/s",
          flush=True)
    problem = KickProblem(robot, params)
    ipopt = _ipopt(args)
    res = plan(robot, problem, Path(args.out), verbose=not args.quiet, verify_fn=verify_plan, ipopt=ipopt,
               gait={"kind": "kick", "preset": args.preset, "parameters": params.model_dump()},
               warm_start=args.warm_start)
    return _planned(res, args)


def _verify(args: argparse.Namespace) -> int:
    from unigait.verify import format_report, verify_plan

    report = verify_plan(Path(args.dir))
    print(format_report(report))
    return 0 if report["pass"] else 1


def _simulate(args: argparse.Namespace) -> int:
    from unigait.sim.render import select_backend

    select_backend()  # MUJOCO_GL must be chosen before MuJoCo is imported
    from unigait.sim.replay import simulate

    report = simulate(Path(args.dir), cycles=args.cycles, video=args.video)
    print(f"report written to {Path(args.dir) / 'sim.json'}")
    return 0 if report["stayed_up"] else 1


def _report(args: argparse.Namespace) -> int:
    from unigait.report.html import write_report

    out = write_report([args.dir, *([args.dir_b] if args.dir_b else [])], args.out, animation=not args.no_animation)
    print(f"report written to {out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="unigait", description="3D gait planning for biped humanoid robots")
    p.add_argument("--version", action="version", version=f"unigait {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    robot = sub.add_parser("robot", help="inspect a robot").add_subparsers(dest="robot_command", required=True)
    show = robot.add_parser("show", help="print bodies, joints by role with limits, soles, mass, leg length")
    show.add_argument("robot", nargs="?", default="kid13", help="bundled robot name or spec file (default kid13)")
    show.set_defaults(func=_robot_show)

    plan = sub.add_parser("plan", help="plan a gait (and write its report)",
                          description="Solve, write and verify a plan directory, then write its HTML report "
                                      "(DIR/report.html) unless --no-report.",
                          epilog=PLAN_EXIT).add_subparsers(dest="gait_kind", required=True)
    def common(sp, default_out: str) -> None:
        sp.add_argument("--gait", metavar="FILE.toml", help="gait parameters from a TOML file (override the preset)")
        sp.add_argument("--set", action="append", metavar="NAME=VALUE", help="override one parameter (repeatable)")
        sp.add_argument("--robot", default="kid13", help="bundled robot name or spec file (default kid13)")
        sp.add_argument("--out", default=default_out, help=f"output directory (default {default_out})")
        sp.add_argument("--quiet", action="store_true", help="no solver progress")
        sp.add_argument("--max-iter", type=int, default=None, help="IPOPT iteration limit (default 1000)")
        sp.add_argument("--linear-solver", choices=["condensed", "mumps"], default=None,
                        help="IPOPT's linear solver: unigait's condensed KKT solver (default) or MUMPS")
        sp.add_argument("--obstacle", metavar="X,HEIGHT,DEPTH", default=None,
                        help="a box to step over: near edge x [m] in the plan's world frame, height and depth [m]")
        sp.add_argument("--no-report", action="store_true",
                        help="do not write DIR/report.html (by default it is written after a verified plan)")
        sp.add_argument("--no-animation", action="store_true", help="leave the report's GIF out (faster)")
        sp.epilog = PLAN_EXIT

    cyc = plan.add_parser("cyclic", help="one cyclic walking step (repeats by mirroring)")
    cyc.add_argument("--preset", default="dynamic", choices=["static", "dynamic"],
                     help="paper Sect. 5: static 0.15 m/s or dynamic 0.4 m/s (default dynamic)")
    common(cyc, "out/cyclic")
    cyc.add_argument("--verbose", action="store_true", help="print the problem's constraint blocks first")
    warm = ("start from a previous plan directory of the same gait (re-planning after a parameter change); "
            "its multipliers too when the problem's rows are the same")
    cyc.add_argument("--warm-start", metavar="DIR", default=None, help=warm)
    sweep = ("plan one gait per value of parameter NAME into OUT/NAME_V, each warm-started from the one before "
             "(on the same NLP where only {})")
    cyc.add_argument("--sweep", metavar="NAME=V1,V2,...", default=None,
                     help=sweep.format("speed or step height changes"))
    cyc.set_defaults(func=_plan_cyclic)
    helps = {"walk": "standing, start gait, N cyclic steps, stop gait, standing (paper Sect. 6.1)",
             "start": "from standing into the cyclic gait: start step and transition step",
             "stop": "from the cyclic gait to standing: transition step and stop step"}
    for kind, text in helps.items():
        sp = plan.add_parser(kind, help=text)
        sp.add_argument("--preset", default="paper-walk", choices=["paper-walk", "static", "dynamic"],
                        help="paper-walk: Sect. 6.1's 0.15 m/s walk (default); static/dynamic: Sect. 5's steps")
        if kind == "walk":
            sp.add_argument("--steps", type=int, default=None, help="cyclic steps between start and stop (default 4)")
        common(sp, f"out/{kind}")
        sp.add_argument("--warm-start", metavar="DIR", default=None,
                        help="start from a previous walk, start or stop plan directory (re-planning after a "
                             "parameter change): each of its solved pieces (start gait, cyclic step, stop gait) "
                             "starts the same piece here, with its multipliers when the rows are the same")
        sp.set_defaults(func=_plan_sequence)
    kick = plan.add_parser("kick", help="kick a ball from standing (paper Sect. 6.2)")
    kick.add_argument("--preset", default="paper-kick", choices=["paper-kick"],
                      help="paper-kick: ball at (0.02, 0.065) m, 2 m/s (default)")
    common(kick, "out/kick")
    kick.add_argument("--warm-start", metavar="DIR", default=None, help=warm)
    kick.add_argument("--sweep", metavar="NAME=V1,V2,...", default=None,
                      help=sweep.format("ball_x, kick_speed or follow_through changes"))
    kick.set_defaults(func=_plan_kick)

    ver = sub.add_parser("verify", help="re-check a plan directory with Pinocchio")
    ver.add_argument("dir", help="plan directory")
    ver.set_defaults(func=_verify)

    sim = sub.add_parser("simulate", help="replay a plan directory in MuJoCo (exit 1 if the robot falls)")
    sim.add_argument("dir", help="plan directory")
    sim.add_argument("--cycles", type=int, default=10, help="steps of a cyclic plan to replay (default 10)")
    sim.add_argument("--video", action="store_true", help="also write DIR/sim.gif and DIR/sim_strip.png")
    sim.set_defaults(func=_simulate)

    rep = sub.add_parser("report", help="figures, animation and an HTML page of a plan (or two, compared)")
    rep.add_argument("dir", help="plan directory")
    rep.add_argument("dir_b", nargs="?", help="a second plan directory, overlaid on the first")
    rep.add_argument("--out", metavar="FILE", help="HTML file to write (default DIR/report.html)")
    rep.add_argument("--no-animation", action="store_true", help="leave the GIF out (faster)")
    rep.set_defaults(func=_report)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except UnigaitError as exc:
        print(f"unigait: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("unigait: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
