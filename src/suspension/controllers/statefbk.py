"""Linear state-feedback baselines on the same machinery: LQR and single-rule constrained H-inf."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from suspension.controllers.pdc import PDCController
from suspension.design.spec import HinfSpec
from suspension.model.params import VehicleParams
from suspension.model.plant import FullCar

__all__ = ["lqr_gain", "lqr_controller", "LQR_WEIGHTS", "single_rule_spec"]

# Cost: integral of sum_i accel_i^2 + (defl_i / 0.01 m)^2 + (u_i / 1 kN)^2, in (m/s^2)^2 units.
LQR_WEIGHTS = {"accel": 1.0, "deflection_ref_m": 0.01, "force_ref_n": 1000.0}


def lqr_gain(vehicle: VehicleParams | None = None, weights: dict | None = None) -> np.ndarray:
    """LQR gain ``u = K x`` (4 x 14) on the minimal realization, via python-control.

    The cost weights the corner accelerations (``C x + D u``, so with cross terms), the
    deflections against ``deflection_ref_m`` and the forces against ``force_ref_n``.

    Parameters
    ----------
    vehicle : VehicleParams, optional
    weights : dict, optional
        Overrides of :data:`LQR_WEIGHTS`.

    Returns
    -------
    ndarray (4, 14)

    Examples
    --------
    >>> lqr_gain().shape
    (4, 14)
    """
    import control

    w = {**LQR_WEIGHTS, **(weights or {})}
    m = FullCar(vehicle).minimal
    C, D, Cd = m.C_accel, m.D_accel, m.C_deflection
    Q = w["accel"] * C.T @ C + Cd.T @ Cd / w["deflection_ref_m"] ** 2
    R = w["accel"] * D.T @ D + np.eye(4) / w["force_ref_n"] ** 2
    N = w["accel"] * C.T @ D
    K, _, _ = control.lqr(m.A, m.B_u, Q, R, N)
    return -np.asarray(K)


def single_rule_spec(spec: HinfSpec) -> HinfSpec:
    """One rule weighting every corner's acceleration, with every rattle and force bound: the
    constrained H-infinity design in the style of Chen & Guo (2005). Of a two-gain spec
    (``clearance``) it is the comfort rule alone.

    Parameters
    ----------
    spec : HinfSpec

    Returns
    -------
    HinfSpec
        Named ``<name>-single``, with the one rule (1, 1, 1, 1).

    Examples
    --------
    >>> from suspension.design import preset_spec
    >>> single_rule_spec(preset_spec("paper")).rules
    ((1, 1, 1, 1),)
    """
    # the two-gain form's single rule is its comfort rule: the per-rule problem on one rule
    return replace(spec, name=f"{spec.name}-single", rules=((1, 1, 1, 1),), rule_form="per-rule",
                   clearance_stiffness_n_per_m=0.0, clearance_damping_ns_per_m=0.0)


def lqr_controller(vehicle: VehicleParams, force_limit_n: float) -> PDCController:
    """The LQR gain of :func:`lqr_gain` as a one-rule PDC controller.

    Parameters
    ----------
    vehicle : VehicleParams
    force_limit_n : float
        Forces are saturated here (N).

    Returns
    -------
    PDCController
        One rule, named ``lqr``.

    Examples
    --------
    >>> from suspension.model.params import VehicleParams
    >>> lqr_controller(VehicleParams(), 13350.0).name
    'lqr'
    """
    return PDCController(lqr_gain(vehicle)[None], None, force_limit_n, rules=np.ones((1, 4)), name="lqr")
