import os

import numpy as np
import pytest
from hypothesis import settings

import stickslip as ss

# CI runs the property tests on a fixed sequence of examples (a run that passes passes again);
# elsewhere each run draws new ones, which is how a generator's corner case is found
settings.register_profile("ci", derandomize=True)
if os.environ.get("CI"):
    settings.load_profile("ci")


@pytest.fixture(scope="session")
def paper():
    return ss.paper_model()


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
