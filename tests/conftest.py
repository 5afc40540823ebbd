import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

from wpcn_opt import Scenario  # noqa: E402


@pytest.fixture(scope="session")
def paper1():
    return Scenario.paper(1, seed=0)


@pytest.fixture(scope="session")
def paper4():
    return Scenario.paper(4, seed=0)
