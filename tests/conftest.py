import numpy as np
import pytest

from unigait.robot import load_robot


@pytest.fixture(scope="session")
def kid13():
    return load_robot("kid13")


@pytest.fixture
def rng():
    return np.random.default_rng(20261214)


#: The static preset itself (about a minute on the CI machine).  With fewer sections
#: (``--set sections=2``) the swing sole dips ~2 mm below the ground between nodes and the
#: verifier rightly refuses the plan, so CI plans the preset as it ships.
CI_PLAN = ["--preset", "static", "--quiet"]


def _plan_once(tmp_path_factory, name: str, argv: list[str]):
    """Plan with the real CLI (``unigait plan ARGV --out DIR``) into a fresh session directory, or,
    when $UNIGAIT_TEST_REUSE names a directory, into DIR/<name> there if it is not a plan yet and
    reuse it in later sessions (for a developer's quick reruns: delete it after changing the
    planner; CI never sets it)."""
    import os
    from pathlib import Path

    from unigait.cli import main

    reuse = os.environ.get("UNIGAIT_TEST_REUSE")
    out = Path(reuse) / name if reuse else tmp_path_factory.mktemp("plans") / name
    if not (out / "plan.json").is_file():
        code = main(["plan", *argv, "--out", str(out)])
        assert code == 0, f"planning {name} ({' '.join(argv)}) failed"
    return out


@pytest.fixture(scope="session")
def static_plan_dir(tmp_path_factory):
    """The static step planned once per test session with the real CLI (solve, write, verify, and
    the report, which ``unigait plan`` writes by default)."""
    return _plan_once(tmp_path_factory, "static", ["cyclic", *CI_PLAN])


@pytest.fixture(scope="session")
def walk_plan_dir(tmp_path_factory):
    """A whole walk (start, one cyclic step, stop) planned and verified once per session with the CLI
    (no report: the tests draw its figures themselves)."""
    return _plan_once(tmp_path_factory, "walk", ["walk", "--steps", "1", "--quiet", "--no-report"])


@pytest.fixture(scope="session")
def kick_plan_dir(tmp_path_factory):
    """The paper's kick planned and verified once per session with the CLI (no report)."""
    return _plan_once(tmp_path_factory, "kick", ["kick", "--quiet", "--no-report"])


#: The box of the obstacle fixture: near edge x, height, depth [m] (between the swing footholds).
CI_OBSTACLE = (-0.02, 0.03, 0.04)


@pytest.fixture(scope="session")
def obstacle_plan_dir(tmp_path_factory):
    """The static step over a 3 cm box in the swing foot's lane, planned and verified once per
    session with the CLI (no report).  Tests that change it work on a copy."""
    box = ",".join(f"{v:g}" for v in CI_OBSTACLE)
    return _plan_once(tmp_path_factory, "obstacle", ["cyclic", "--preset", "static", f"--obstacle={box}", "--quiet",
                                                      "--no-report"])
