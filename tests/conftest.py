import numpy as np
import pytest

from unigait.robot import load_robot


@pytest.fixture(scope="session")
def kid13():
    return load_robot("kid13")


@pytest.fixture
def rng():
    return np.random.default_rng(20261214)
