"""The ``unigait`` command line."""

from __future__ import annotations

import argparse
import sys

from unigait import __version__
from unigait.errors import UnigaitError


def _robot_show(args: argparse.Namespace) -> int:
    from unigait.robot import load_robot
    from unigait.robot.summary import robot_summary

    print(robot_summary(load_robot(args.robot)))
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="unigait", description="3D gait planning for biped humanoid robots")
    p.add_argument("--version", action="version", version=f"unigait {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    robot = sub.add_parser("robot", help="inspect a robot").add_subparsers(dest="robot_command", required=True)
    show = robot.add_parser("show", help="print bodies, joints by role with limits, soles, mass, leg length")
    show.add_argument("robot", nargs="?", default="kid13", help="bundled robot name or spec file (default kid13)")
    show.set_defaults(func=_robot_show)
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
