import numpy as np
import pytest

import sqpglide as sg

DEG = np.pi / 180.0


@pytest.fixture(scope="session")
def ref_airframe():
    return sg.get_airframe("reference")


@pytest.fixture(scope="session")
def scenario():
    return sg.get_scenario("thesis")
