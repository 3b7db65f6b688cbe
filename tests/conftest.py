import numpy as np
import pytest

from symquad import params


@pytest.fixture(scope="session")
def P():
    return params.load()


@pytest.fixture
def rng():
    return np.random.default_rng(20261214)
