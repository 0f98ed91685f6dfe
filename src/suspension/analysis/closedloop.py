"""The linear closed loop of the full car with a state-feedback outer controller, for python-control.

The plant is :meth:`suspension.model.plant.FullCar.to_statespace` (14 states, inputs the four
actuator forces and the four road displacements). A state-feedback controller ``u = K x_d`` with an
ideal actuator (the actual force is the desired one, no saturation) closes the force inputs:

* an LQR gain is ``(4, 14)`` on the plant state ``x`` (``make_controller("lqr", cfg).gains`` is
  ``(1, 4, 14)``: one rule);
* an H-infinity gain is ``(4, 18)`` on the design state ``x_d = [x, z0]``, whose last four states
  are the road-shaping filter's ``z0`` (:meth:`~suspension.model.plant.FullCar.design`). Run on the
  car, ``z0`` is the road displacement under each corner (docs/architecture.md, "Design
  realization"), so its columns ``K_r`` act on the road input directly; a design's ``gains`` are
  ``(R, 4, 18)``, one per fuzzy rule (``R = 16`` for ``fuzzy-hinf``, 1 for ``hinf``).

With ``K = [K_x, K_r]`` (``K_r = 0`` for a 14-column gain) and the plant's
``x' = A x + B_u u + B_w y0``, ``y = C x + D_u u + D_w y0`` the closed loop is
``x' = (A + B_u K_x) x + (B_w + B_u K_r) y0`` and ``y = (C + D_u K_x) x + (D_w + D_u K_r) y0``: 14
states whatever the gain's width. A fuzzy design blends its rules by the deflections (PDC), which is
not linear; its linear pictures are the rules' closed loops, one each (:func:`rule_closed_loop`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from suspension.exceptions import ParameterError, ParameterTypeError
from suspension.model.params import CORNERS, VehicleParams
from suspension.model.plant import FullCar
from suspension.validation import check_array, check_type, short_repr

__all__ = ["closed_loop", "rule_closed_loop", "closed_loop_poles"]


def _check_gain(gain: Any, what: str) -> np.ndarray:
    K = check_array(what, gain, finite=False)
    if K.ndim == 3 and K.shape[0] == 1:
        K = K[0]
    if K.ndim != 2 or K.shape[0] != 4 or K.shape[1] not in (14, 18):
        raise ParameterError(f"{what}: shape {K.shape}; must be (4, 14) on the plant state, (4, 18) on the"
                             " design state with the road-filter states last, or (1, 4, 14 or 18): one rule")
    if not np.all(np.isfinite(K)):
        raise ParameterError(f"{what}: holds a NaN or infinite entry; a gain is finite numbers (N per state unit)")
    return K


def closed_loop(vehicle: VehicleParams | None = None, gain: np.ndarray | None = None, *,
                name: str = "closed_loop") -> Any:
    """The car closed by ``u = K x_d`` (ideal actuator) as a named ``control.StateSpace``.

    Parameters
    ----------
    vehicle : VehicleParams, optional
        The car (default the paper's Table 2).
    gain : ndarray, optional
        ``K`` in N per state unit: ``(4, 14)`` on the plant state (LQR; states in
        ``FullCar.minimal.states`` order, :func:`suspension.controllers.statefbk.lqr_gain`), or
        ``(4, 18)`` on the design state whose last four entries are the road-filter states ``z0``,
        equal to the road displacement under each corner (an H-infinity rule, ``design.gains[j]``
        of shape ``(R, 4, 18)``). ``(1, 4, n)``, a one-rule controller's ``gains``, is taken as its
        rule. ``None`` or zeros: the passive car.
    name : str
        The system's name in python-control.

    Returns
    -------
    control.StateSpace
        14 states (``heave_m`` ... ``wheel_rate_RL_mps``), inputs ``road_<C>`` (m) for C in FR,
        FL, RR, RL, outputs those of :meth:`~suspension.model.plant.FullCar.to_statespace`
        (``body_accel_<C>`` m/s^2, ``deflection_<C>`` m, ``tyre_deflection_<C>`` m,
        ``tyre_load_<C>`` N, ``heave_accel`` m/s^2, ``pitch_accel``, ``roll_accel`` rad/s^2)
        followed by ``force_<C>``, the actuator force (N).

    Raises
    ------
    ParameterError
        A gain of another shape, or with a NaN or infinite entry.

    Examples
    --------
    >>> import numpy as np
    >>> from suspension.controllers.statefbk import lqr_gain
    >>> sys = closed_loop(gain=lqr_gain())
    >>> sys.nstates, sys.ninputs, sys.noutputs, sys.input_labels[0], sys.output_labels[4]
    (14, 4, 23, 'road_FR', 'deflection_FR')
    >>> bool(np.all(closed_loop().poles().real < 0))  # the passive car is stable
    True
    """
    import control  # interop dependency, imported only here

    if vehicle is not None:
        check_type("vehicle", vehicle, VehicleParams)
    check_type("name", name, str)
    car = FullCar(vehicle)
    plant = car.to_statespace()
    n = plant.nstates
    K = np.zeros((4, 18)) if gain is None else _check_gain(gain, "gain")
    K_x, K_r = K[:, :n], (K[:, n:] if K.shape[1] == 18 else np.zeros((4, 4)))
    A, B, C, D = (np.asarray(m) for m in (plant.A, plant.B, plant.C, plant.D))
    B_u, B_w, D_u, D_w = B[:, :4], B[:, 4:], D[:, :4], D[:, 4:]
    A_cl = A + B_u @ K_x
    B_cl = B_w + B_u @ K_r
    C_cl = np.vstack([C + D_u @ K_x, K_x])
    D_cl = np.vstack([D_w + D_u @ K_r, K_r])
    outputs = list(plant.output_labels) + [f"force_{c}" for c in CORNERS]
    return control.ss(A_cl, B_cl, C_cl, D_cl, states=list(plant.state_labels),
                      inputs=[f"road_{c}" for c in CORNERS], outputs=outputs, name=name)


def rule_closed_loop(vehicle: VehicleParams | None, gains: np.ndarray, rule: int, *, name: str | None = None) -> Any:
    """The closed loop of rule ``rule`` of a (fuzzy) design: :func:`closed_loop` with ``gains[rule - 1]``.

    Parameters
    ----------
    vehicle : VehicleParams or None
        The car (None: the paper's Table 2).
    gains : ndarray
        ``(R, 4, 14)`` or ``(R, 4, 18)``: a design's ``gains`` (``Design.gains``, H-infinity
        ``(R, 4, 18)`` with the road-filter states last) or a controller's (``PDCController.gains``;
        LQR ``(1, 4, 14)``).
    rule : int
        The rule, numbered 1..R as in the paper's Table 1 (:data:`suspension.model.fuzzy.RULES`).
    name : str, optional
        The system's name (default ``rule_<rule>``).

    Returns
    -------
    control.StateSpace
        As :func:`closed_loop`.

    Raises
    ------
    ParameterError
        ``gains`` not of shape (R, 4, 14 or 18), or ``rule`` not a whole number in 1..R.

    Examples
    --------
    >>> import numpy as np
    >>> sys = rule_closed_loop(None, np.zeros((16, 4, 18)), 16)
    >>> sys.name, sys.nstates
    ('rule_16', 14)
    """
    G = check_array("gains", gains, finite=False)
    if G.ndim != 3 or G.shape[1] != 4 or G.shape[2] not in (14, 18):
        raise ParameterError(f"gains: shape {G.shape}; must be (rules, 4, 14 or 18)")
    if name is not None:
        check_type("name", name, str)
    R = G.shape[0]
    if isinstance(rule, bool) or not isinstance(rule, int | np.integer) or not 1 <= rule <= R:
        raise ParameterError(f"rule = {rule!r}: must be a whole number from 1 to {R} (the design's rules)")
    return closed_loop(vehicle, G[int(rule) - 1], name=name or f"rule_{int(rule)}")


def closed_loop_poles(sys: Any) -> np.ndarray:
    """The poles of a closed loop, refusing an unstable one.

    Parameters
    ----------
    sys : control.StateSpace
        A closed loop (:func:`closed_loop`).

    Returns
    -------
    ndarray
        Its poles (1/s), every real part < 0.

    Raises
    ------
    ParameterError
        A pole with a real part >= 0: the loop has no steady-state frequency response.

    Examples
    --------
    >>> float(closed_loop_poles(closed_loop()).real.max()) < 0
    True
    """
    A = getattr(sys, "A", None)
    if A is None or not hasattr(sys, "name"):
        raise ParameterTypeError(f"sys = {short_repr(sys)}: must be a control.StateSpace (closed_loop makes one)")
    poles = np.linalg.eigvals(check_array("sys.A", A, ndim=2))
    worst = poles[np.argmax(poles.real)]
    if not worst.real < 0:
        raise ParameterError(f"closed loop {sys.name!r}: pole {complex(worst):.4g} 1/s is not stable (real part >= 0);"
                             " an unstable loop has no frequency response")
    return poles
