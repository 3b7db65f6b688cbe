import numpy as np
import pytest

from symquad import params


@pytest.fixture(scope="session")
def P():
    return params.load()


@pytest.fixture
def rng():
    return np.random.default_rng(20261214)


def pytest_addoption(parser):
    parser.addoption("--slow", action="store_true",
                     help="also run the tests marked slow (CI's .ci/run does: pytest --slow -m slow)")


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: minutes-long; skipped unless --slow (run by .ci/run)")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--slow"):
        return
    skip = pytest.mark.skip(reason="slow: run with --slow (CI's .ci/run)")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)
