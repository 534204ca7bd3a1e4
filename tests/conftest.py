import pytest

from mjslew import scenario


@pytest.fixture(scope="session")
def paper():
    return scenario.load("paper")
