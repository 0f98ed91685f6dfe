"""Observation, OuterController, PassiveController (moved from suspension.simulation.engine)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from suspension.model.batch import CarBatch

__all__ = ['Observation', 'OuterController', 'PassiveController']


@dataclass(frozen=True)
class Observation:
    """What the outer controller sees at a sample: time, plant state and road under each corner."""

    t: float
    x: np.ndarray  # (N,14)
    road_m: np.ndarray  # (N,4)
    road_vel_mps: np.ndarray  # (N,4)
    force_n: np.ndarray  # (N,4) actual actuator forces at this instant


class OuterController(Protocol):
    """State (and road) -> four desired corner forces (N), batch-wise."""

    name: str

    def __call__(self, obs: Observation, car: CarBatch) -> np.ndarray: ...


class PassiveController:
    """No actuator force: the passive car."""

    name = "passive"

    def __call__(self, obs: Observation, car: CarBatch) -> np.ndarray:
        return np.zeros((obs.x.shape[0], 4))


