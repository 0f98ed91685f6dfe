"""Parallel distributed compensation: the T-S fuzzy (and plain state-feedback) outer controller,
and the compiled core's record of a batch of them."""

from __future__ import annotations

from collections.abc import Sequence
from functools import cached_property
from typing import Any

import numpy as np

from suspension import core
from suspension.controllers.base import Observation, PassiveController
from suspension.exceptions import ParameterError
from suspension.model.batch import CarBatch
from suspension.model.fuzzy import RULES, Membership

__all__ = ["PDCController", "controller_record"]


class PDCController:
    """Parallel distributed compensation ``u = sat(sum_j h_j(x) K_j x_d)``.

    ``x_d`` is the design state: the 14 plant states, followed by the road displacement under each
    corner when the design used the road-shaping filter (18 states). Forces are saturated at
    ``force_limit_n``. The law is :func:`suspension.core.pdc_force`; calling the controller
    evaluates it for a batch.

    Parameters
    ----------
    gains : (R, 4, n) one gain per rule, n = 14 or 18.
    membership : the premise membership (None for a single rule).
    force_limit_n : saturation of the desired force (N).
    rules : (R, 4) premises (default the paper's Table 1).
    name : the controller's name in outputs.
    design_sha256 : the design file the gains came from (provenance).
    design_preset : the name of the design's preset (provenance: what was flown).

    Raises
    ------
    ParameterError
        Gains not of shape (R, 4, 14 or 18), rules not (R, 4), or several rules without a membership.

    Examples
    --------
    >>> import numpy as np
    >>> from suspension import VehicleParams
    >>> ctrl = PDCController(np.zeros((1, 4, 14)), None, 1000.0, rules=np.ones((1, 4)), name="zero")
    >>> obs = Observation(0.0, np.zeros((2, 14)), np.zeros((2, 4)), np.zeros((2, 4)), np.zeros((2, 4)))
    >>> ctrl(obs, CarBatch(VehicleParams(), n=2)).shape
    (2, 4)
    """

    def __init__(self, gains: np.ndarray, membership: Membership | None, force_limit_n: float,
                 rules: np.ndarray = RULES, name: str = "fuzzy-hinf", design_sha256: str | None = None,
                 design_preset: str | None = None) -> None:
        self.gains = np.asarray(gains, dtype=float)  # (R,4,n)
        self.design_sha256 = design_sha256  # the design file these gains came from (provenance)
        self.design_preset = design_preset
        self.design_file: str | None = None  # the file the design was read from (set by scenario.build_controller)
        self.rules = rules
        self.membership = membership
        self.force_limit_n = force_limit_n
        self.name = name
        if self.gains.ndim != 3 or self.gains.shape[1] != 4 or self.gains.shape[2] not in (14, 18):
            raise ParameterError(f"gains: shape {self.gains.shape}; must be (rules, 4, 14 or 18)")
        if np.shape(rules) != (self.gains.shape[0], 4):
            raise ParameterError(f"rules: shape {np.shape(rules)}; must be ({self.gains.shape[0]}, 4), one row per"
                                 " rule")
        if self.gains.shape[0] > 1 and membership is None:
            raise ParameterError(f"controller {name!r}: {self.gains.shape[0]} rules need a membership")

    def design_state(self, obs: Observation) -> np.ndarray:
        """The design state ``x_d`` (N, n) of an observation.

        Parameters
        ----------
        obs : Observation
            The plant state and road of N scenarios.

        Returns
        -------
        ndarray
            (N, 14) the plant state, or (N, 18) with the road displacement under each corner (m)
            appended, as the gains' width asks.
        """
        n = self.gains.shape[2]
        return obs.x if n == 14 else np.concatenate([obs.x, obs.road_m], axis=1)

    def kernel_fields(self) -> tuple:
        """(gains (R,4,n), rules (R,4), membership low, high, shape code, force limit) for
        :func:`controller_record`.

        Returns
        -------
        tuple
            ``(gains, rules, low_m, high_m, shape_code, force_limit_n)``; without a membership
            ``0, 1`` and the cosine shape (unused by a single rule).
        """
        mem = self.membership
        low, high, shape = (mem.low_m, mem.high_m, mem.shape_code) if mem is not None else \
            (0.0, 1.0, core.SHAPE_COSINE)
        return self.gains, np.asarray(self.rules, dtype=float), low, high, shape, float(self.force_limit_n)

    @cached_property
    def record(self) -> core.ControllerRecord:
        """A one-scenario :class:`suspension.core.ControllerRecord` of this controller."""
        return controller_record([self])

    def __call__(self, obs: Observation, car: CarBatch) -> np.ndarray:
        """Desired forces (N,4) for the observation (a batch) on ``car``.

        Parameters
        ----------
        obs : Observation
            The plant state and road of N scenarios at this sample.
        car : CarBatch
            Their vehicles.

        Returns
        -------
        ndarray
            (N, 4) desired corner forces (N), FR, FL, RR, RL.
        """
        n = obs.x.shape[0]
        rec = self.record._replace(index=np.zeros(n, dtype=np.int64))
        c = np.ascontiguousarray
        return core.pdc_force_batch(c(obs.x, dtype=float), c(obs.road_m, dtype=float), car.record, rec)


def _passive_fields() -> tuple:
    # the zero gain: exactly zero force, as PassiveController's
    return np.zeros((1, 4, 14)), np.ones((1, 4)), 0.0, 1.0, core.SHAPE_COSINE, np.inf


def controller_record(controllers: Sequence[Any]) -> core.ControllerRecord:
    """The :class:`~suspension.core.ControllerRecord` of one PDC-form controller (or ``None`` /
    :class:`PassiveController`: passive) per scenario; scenarios given the same object share a gain set.

    Parameters
    ----------
    controllers : sequence
        One :class:`PDCController`, :class:`PassiveController` or ``None`` per scenario.

    Returns
    -------
    ControllerRecord
        The distinct gain sets, padded to the most rules and the widest design state (14 or
        18), and ``index``: each scenario's gain set.

    Raises
    ------
    ParameterError
        An empty batch, or a controller that is not PDC-form (drive those from Python with
        :func:`suspension.core.step_batch`).

    Examples
    --------
    >>> rec = controller_record([None, None])
    >>> rec.index.tolist(), rec.gains.shape
    ([0, 0], (1, 1, 4, 14))
    >>> zero = PDCController(np.zeros((1, 4, 14)), None, 1000.0, rules=np.ones((1, 4)))
    >>> controller_record([zero, None, zero]).index.tolist()  # the same object, the same gain set
    [0, 1, 0]
    """
    if not controllers:
        raise ParameterError("controller_record: an empty batch")
    sets: list[tuple] = []
    seen: dict[int, int] = {}
    index = np.empty(len(controllers), dtype=np.int64)
    for k, c in enumerate(controllers):
        if id(c) not in seen:
            if c is None or isinstance(c, PassiveController):
                fields = _passive_fields()
            elif isinstance(c, PDCController):
                fields = c.kernel_fields()
            else:
                raise ParameterError(f"controller_record: {type(c).__name__} is not a PDC-form controller"
                                     " (drive it from Python with step_batch)")
            seen[id(c)] = len(sets)
            sets.append(fields)
        index[k] = seen[id(c)]
    n_rules = max(s[0].shape[0] for s in sets)
    nd = max(s[0].shape[2] for s in sets)
    gains = np.zeros((len(sets), n_rules, 4, nd))
    rules = np.zeros((len(sets), n_rules, 4))
    for g, s in enumerate(sets):
        gains[g, :s[0].shape[0], :, :s[0].shape[2]] = s[0]
        rules[g, :s[1].shape[0]] = s[1]
    return core.ControllerRecord(
        gains, rules, np.array([s[0].shape[0] for s in sets], dtype=np.int64),
        np.array([s[0].shape[2] == 18 for s in sets], dtype=np.bool_),
        np.array([s[2] for s in sets], dtype=float), np.array([s[3] for s in sets], dtype=float),
        np.array([s[4] for s in sets], dtype=np.int64), np.array([s[5] for s in sets], dtype=float), index)
