import numpy as np
import pytest

from unigait.robot import load_robot


@pytest.fixture(scope="session")
def kid13():
    return load_robot("kid13")


@pytest.fixture
def rng():
    return np.random.default_rng(20261214)


#: A reduced-size static step: fewer spline sections and nodes than the preset, same physics.
REDUCED = ["--preset", "static", "--set", "sections=2", "--quiet"]


@pytest.fixture(scope="session")
def static_plan_dir(tmp_path_factory):
    """Plan a reduced-size static step once per test session with the real CLI (solve, write,
    verify), and hand its directory to the tests."""
    from unigait.cli import main

    out = tmp_path_factory.mktemp("plans") / "static"
    code = main(["plan", "cyclic", *REDUCED, "--out", str(out)])
    assert code == 0, "planning the reduced static step failed"
    return out
