import numpy as np
import pytest

from suspension.model.params import VehicleParams


@pytest.fixture
def linear_vehicle() -> VehicleParams:
    return VehicleParams(bump_stops=False, tyre_liftoff=False)


@pytest.fixture
def rng():
    return np.random.default_rng(1234)
