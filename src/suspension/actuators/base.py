"""InnerLoop, IdealActuator (moved from suspension.simulation.engine)."""

from __future__ import annotations

from typing import Protocol

import numpy as np

__all__ = ['InnerLoop', 'IdealActuator']


class InnerLoop(Protocol):
    """Desired -> actual corner force. States live in the engine's state vector."""

    name: str
    n_states: int

    def initial_state(self, n: int) -> np.ndarray: ...
    def force(self, s: np.ndarray) -> np.ndarray: ...
    def derivative(self, s: np.ndarray, f_desired: np.ndarray, rel_vel: np.ndarray,
                   rel_acc: np.ndarray) -> np.ndarray: ...
    def signals(self, s: np.ndarray, f_desired: np.ndarray, rel_vel: np.ndarray,
                rel_acc: np.ndarray) -> dict[str, np.ndarray]: ...


class IdealActuator:
    """The actual force equals the desired force at every instant (no states)."""

    name = "ideal"
    n_states = 0

    def __init__(self, force_limit_n: float = np.inf) -> None:
        self.force_limit_n = force_limit_n

    def initial_state(self, n: int) -> np.ndarray:
        return np.zeros((n, 0))

    def force(self, s: np.ndarray) -> np.ndarray:  # pragma: no cover - not used, desired passes
        raise RuntimeError("IdealActuator has no force state")

    def derivative(self, s, f_desired, rel_vel, rel_acc):
        return np.zeros_like(s)

    def signals(self, s, f_desired, rel_vel, rel_acc):
        return {}


