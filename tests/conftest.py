import numpy as np
import pytest

import stickslip as ss


@pytest.fixture(scope="session")
def paper():
    return ss.paper_model()


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
