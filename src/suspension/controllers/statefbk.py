"""Linear state-feedback baselines on the same machinery: LQR and single-rule constrained H-inf."""

from __future__ import annotations

import numpy as np

from suspension.controllers.pdc import PDCController
from suspension.design.spec import single_rule_spec  # noqa: F401  (its home was here; re-exported)
from suspension.exceptions import ParameterError
from suspension.model.params import LqrParams, VehicleParams
from suspension.model.plant import FullCar

__all__ = ["lqr_gain", "lqr_controller", "LQR_WEIGHTS", "single_rule_spec"]

#: Cost: integral of sum_i accel_i^2 + (defl_i / 0.01 m)^2 + (u_i / 1 kN)^2 + (tyre load_i / tyre_load_ref_n)^2,
#: in (m/s^2)^2 units: the defaults of the config's ``[lqr]`` table (:class:`~suspension.model.params.LqrParams`).
LQR_WEIGHTS = LqrParams().weights()


def lqr_gain(vehicle: VehicleParams | None = None, weights: dict | None = None) -> np.ndarray:
    """LQR gain ``u = K x`` (4 x 14) on the minimal realization.

    The Riccati equation is solved as ``control.lqr`` solves it without slycot (scipy's
    ``solve_continuous_are`` with the cross term and ``e = I``, then ``K = R^-1 (B' X + N')``):
    the same numbers to the bit (tests/test_outer_loop.py), without importing python-control
    (a second or more of every start-up that makes an LQR gain).

    The cost weights the corner accelerations (``C x + D u``, so with cross terms), the
    deflections against ``deflection_ref_m``, the forces against ``force_ref_n`` and the dynamic
    tyre loads against ``tyre_load_ref_n``. The dynamic tyre load ``k_t (y_u - y0)`` depends on the
    road, which a state feedback does not see: the cost takes its state part ``k_t C_tyre x``, the
    wheel's own displacement times the tyre stiffness (what the gain can act on: the wheel hop).
    Why its default is what it is: :class:`~suspension.model.params.LqrParams`.

    Parameters
    ----------
    vehicle : VehicleParams, optional
    weights : dict, optional
        Overrides of :data:`LQR_WEIGHTS` (``accel``, ``deflection_ref_m``, ``force_ref_n``,
        ``tyre_load_ref_n``;
        :meth:`LqrParams.weights <suspension.model.params.LqrParams.weights>`).

    Returns
    -------
    ndarray (4, 14)

    Raises
    ------
    ParameterError
        An unknown weight, or one :class:`~suspension.model.params.LqrParams` refuses.

    Examples
    --------
    >>> lqr_gain().shape
    (4, 14)
    """
    from scipy.linalg import solve_continuous_are

    w = {**LQR_WEIGHTS, **(weights or {})}
    unknown = sorted(set(w) - set(LQR_WEIGHTS))
    if unknown:
        raise ParameterError(f"weights.{unknown[0]}: unknown; allowed: {', '.join(LQR_WEIGHTS)}")
    # the hard limits (the plausible ranges are the [lqr] record's, which made these weights)
    LqrParams(accel_weight=w["accel"], deflection_ref_m=w["deflection_ref_m"], force_ref_n=w["force_ref_n"],
              tyre_load_ref_n=w["tyre_load_ref_n"], allow_implausible=True)
    car = FullCar(vehicle)
    m = car.minimal
    C, D, Cd = m.C_accel, m.D_accel, m.C_deflection
    # the dynamic tyre load k_t (y_u - y0): its state part k_t C_tyre x (the road part is not the state's)
    Ct = np.diag(car.k_t) @ m.C_tyre
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        Q = (w["accel"] * C.T @ C + Cd.T @ Cd / w["deflection_ref_m"] ** 2
             + Ct.T @ Ct / w["tyre_load_ref_n"] ** 2)
        R = w["accel"] * D.T @ D + np.eye(4) / w["force_ref_n"] ** 2
        N = w["accel"] * C.T @ D
    shown = (f"lqr weights accel_weight = {w['accel']:g}, deflection_ref_m = {w['deflection_ref_m']:g},"
             f" force_ref_n = {w['force_ref_n']:g}, tyre_load_ref_n = {w['tyre_load_ref_n']:g}")
    if not (np.isfinite(Q).all() and np.isfinite(R).all() and np.isfinite(N).all()):
        raise ParameterError(f"{shown}: the cost matrices are not finite (1/deflection_ref_m^2, 1/force_ref_n^2 or"
                             " 1/tyre_load_ref_n^2 overflows a float); give references of a physical size"
                             " (see PLAUSIBLE)")
    # symmetric to the bit (a matmul's rounding is not; python-control refuses an asymmetric Q or R)
    Q, R = (Q + Q.T) / 2, (R + R.T) / 2
    eig = np.linalg.eigvalsh(R)
    if not eig.min() > 1e-12 * eig.max():
        raise ParameterError(f"{shown}: the force weight R is not positive definite to working precision"
                             f" (eigenvalues {eig.min():.3g} to {eig.max():.3g}); give references of a physical size")
    A, B = np.array(m.A, ndmin=2, dtype=float), np.array(m.B_u, ndmin=2, dtype=float)
    E = np.eye(A.shape[0])
    try:
        X = solve_continuous_are(A, B, Q, R, s=N, e=E)
        K = np.linalg.solve(R, B.T @ X @ E + N.T)
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        raise ParameterError(f"{shown}: the Riccati equation of this LQR problem has no solution ({exc})") from None
    K = -np.asarray(K)
    if not np.isfinite(K).all():
        raise ParameterError(f"{shown}: the LQR gain is not finite")
    return K


def lqr_controller(vehicle: VehicleParams, force_limit_n: float, weights: dict | None = None) -> PDCController:
    """The LQR gain of :func:`lqr_gain` as a one-rule PDC controller.

    Parameters
    ----------
    vehicle : VehicleParams
    force_limit_n : float
        Forces are saturated here (N).
    weights : dict, optional
        The cost weights (:func:`lqr_gain`); default :data:`LQR_WEIGHTS`.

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
    return PDCController(lqr_gain(vehicle, weights)[None], None, force_limit_n, rules=np.ones((1, 4)), name="lqr")
