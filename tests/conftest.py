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


@pytest.fixture(scope="session")
def static_plan_dir(tmp_path_factory):
    """Plan the static step once per test session with the real CLI (solve, write, verify), and
    hand its directory to the tests."""
    from unigait.cli import main

    out = tmp_path_factory.mktemp("plans") / "static"
    code = main(["plan", "cyclic", *CI_PLAN, "--out", str(out)])
    assert code == 0, "planning the static step failed"
    return out


@pytest.fixture(scope="session")
def walk_plan_dir(tmp_path_factory):
    """A whole walk (start, one cyclic step, stop) planned and verified once per session with the CLI."""
    from unigait.cli import main

    out = tmp_path_factory.mktemp("plans") / "walk"
    code = main(["plan", "walk", "--steps", "1", "--quiet", "--out", str(out)])
    assert code == 0, "planning the walk failed"
    return out


@pytest.fixture(scope="session")
def kick_plan_dir(tmp_path_factory):
    """The paper's kick planned and verified once per session with the CLI."""
    from unigait.cli import main

    out = tmp_path_factory.mktemp("plans") / "kick"
    code = main(["plan", "kick", "--quiet", "--out", str(out)])
    assert code == 0, "planning the kick failed"
    return out
