"""The cascade certificate: plant + outer gains + the linearized hydraulic inner loop.

The outer loop asks for corner forces ``F_d = K x``; the inner loop makes the actuator deliver
them. Linearized at zero load (``F_a = 0``, spool centred, ``theta_hat = theta_nominal``), per
corner, with the exact law and signs of :mod:`suspension.actuators.hydraulic` (docs/assumptions.md,
"Cascade certificate"). The command ``(F_c, F_c')`` the law tracks depends on the actuator's
``command_path``: on the continuous path it is the outer law and its exact derivative,
``F_c = F_d = K x`` and ``F_c' = K x' = K (A x + B_u F_a)`` (the blend's own rate is second order
at the linearization point); on the sampled path it is the command filter's state::

    F_c'' = wc^2 (F_d - F_c) - sqrt(2) wc F_c'                 command filter (Butterworth, wc)
    x_cmd = [q1 v + (F_c' - c1 (F_a - F_c) - k_f a) / theta_hat] / (q2 sqrt(P_s))     ARC, eq. (46)
    x_s   = x_cmd,   or  x_s' = (x_cmd - x_s) / tau             with a servo-valve lag
    F_a'  = theta (-q1 v + q2 sqrt(P_s) x_s) + k_f a            Merritt flow at zero load

with ``v``, ``a`` the suspension's relative velocity and acceleration and the plant
``x' = A x + B_u F_a``. With ``theta = theta_hat`` and no lag the force error obeys
``Z' = -c1 Z`` exactly. Left out, because their linearization at zero load is identically zero:
Lemma 3's robust term (its gain grows with the square of the regressor, zero at rest), the
``sgn(x_s) F_a / A`` term of the valve's pressure drop (its slope is ``|x_s|``-weighted) and the
adaptation ``theta_hat' = eta Z phi`` (a product of two zero quantities: a neutral, decoupled
mode that the projection keeps bounded).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from suspension.model.params import ActuatorParams, ArcParams
from suspension.model.plant import Realization

__all__ = ["inner_loop_model", "cascade_matrices", "inner_bandwidth_radps", "cascade_check",
           "CASCADE_MARGIN"]

#: The cascade must keep at least this fraction of the outer closed loop's own decay rate:
#: ``max Re(cascade) <= CASCADE_MARGIN * max Re(plant + outer gains)``. Half: the inner loop may
#: slow the slowest mode at most twofold, so the outer design's guarantees stay meaningful.
CASCADE_MARGIN = 0.5


def inner_loop_model(actuator: ActuatorParams, arc: ArcParams, lag_s: float = 0.0
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The linearized inner loop of one corner, ``s' = A s + b_v v + b_a a + b_d F_d + b_r F_d'``.

    State ``s = [F_a, F_c, F_c']`` on the sampled command path, ``s = [F_a]`` on the continuous
    one (``actuator.command_path``), and ``x_s`` (m) last with a lag (``lag_s > 0``); the output
    is ``F_a = s[0]``. ``b_r`` is zero on the sampled path (the filter makes its own derivative).

    Parameters
    ----------
    actuator : ActuatorParams
    arc : ArcParams
        Only ``c1`` enters (see the module notes for what is left out and why).
    lag_s : float
        Servo-valve time constant (s); 0: the spool follows its command at once.

    Returns
    -------
    (A, b_v, b_a, b_d, b_r) : ndarrays (k, k), (k,), (k,), (k,), (k,)
        ``k`` = 3 (sampled) or 1 (continuous), one more with a lag.

    Raises
    ------
    ParameterError
        ``lag_s`` not a finite number >= 0.

    Examples
    --------
    >>> import numpy as np
    >>> A, bv, ba, bd, br = inner_loop_model(ActuatorParams(), ArcParams())
    >>> bool(np.isclose(A[0, 0], -ArcParams().c1)), bool(np.isclose(bd[0], ArcParams().c1))  # Z' = -c1 Z
    (True, True)
    """
    from suspension.validation import check_number

    check_number("lag_s", lag_s, lo=0.0, strict=False, unit="s")
    p, c1 = actuator, arc.c1
    th, thn = p.theta, p.theta_nominal
    wc = 2 * np.pi * p.command_filter_hz
    gs = p.q2 * np.sqrt(p.supply_pressure_pa)  # flow per spool travel at zero load
    continuous = p.command_path == "continuous"
    m = 1 if continuous else 3  # [F_a] or [F_a, F_c, F_c']
    k = m + (1 if lag_s > 0 else 0)
    # x_cmd as a row over the state plus its v, a, F_d and F_d' coefficients
    xc = np.zeros(k)
    xc[0] = -c1 / thn / gs
    xc_v, xc_a, xc_d, xc_r = p.q1_m4 / gs, -p.kf / thn / gs, 0.0, 0.0
    A = np.zeros((k, k))
    b_v, b_a, b_d, b_r = np.zeros(k), np.zeros(k), np.zeros(k), np.zeros(k)
    if continuous:  # F_c = F_d, F_c' = F_d'
        xc_d, xc_r = c1 / thn / gs, 1 / thn / gs
    else:
        xc[1], xc[2] = c1 / thn / gs, 1 / thn / gs
        A[1, 2] = 1.0
        A[2, 1], A[2, 2], b_d[2] = -wc * wc, -np.sqrt(2.0) * wc, wc * wc
    if lag_s > 0:
        A[m] = xc / lag_s
        A[m, m] -= 1 / lag_s
        b_v[m], b_a[m], b_d[m], b_r[m] = xc_v / lag_s, xc_a / lag_s, xc_d / lag_s, xc_r / lag_s
        A[0, m] = th * gs
    else:
        A[0] = th * gs * xc
        b_v[0], b_a[0], b_d[0], b_r[0] = th * gs * xc_v, th * gs * xc_a, th * gs * xc_d, th * gs * xc_r
    b_v[0] += -th * p.q1_m4
    b_a[0] += p.kf
    return A, b_v, b_a, b_d, b_r


def cascade_matrices(plant: Realization, gains: np.ndarray, actuator: ActuatorParams, arc: ArcParams,
                     lag_s: float = 0.0) -> np.ndarray:
    """State matrices of plant + outer gains + four linearized inner loops.

    State ``[x (n), F_a (4), F_c (4), F_c' (4) (sampled path only), x_s (4, with a lag)]``;
    ``F_d = K x`` (and, on the continuous path, ``F_d' = K x'``).

    Parameters
    ----------
    plant : Realization
        Its ``A``, ``B_u`` (the force the plant sees is ``F_a``) and ``C_deflection``.
    gains : ndarray (R, 4, n) or (4, n)
        Outer gains over the plant's states (N per state unit).
    actuator, arc : ActuatorParams, ArcParams
    lag_s : float
        Servo-valve time constant (s), 0 for none.

    Returns
    -------
    ndarray (R, n + 4 k, n + 4 k), ``k`` the inner loop's states per corner

    Examples
    --------
    >>> import numpy as np
    >>> from suspension.model.plant import FullCar
    >>> m = FullCar().minimal
    >>> M = cascade_matrices(m, np.zeros((4, 14)), ActuatorParams(command_path="filtered"), ArcParams())
    >>> M.shape, bool(np.linalg.eigvals(M[0]).real.max() < 0)  # the passive car and the filter
    ((1, 26, 26), True)
    >>> cascade_matrices(m, np.zeros((4, 14)), ActuatorParams(), ArcParams()).shape  # continuous: F_a
    (1, 18, 18)
    """
    K = np.asarray(gains, dtype=float)
    K = K[None] if K.ndim == 2 else K
    A, B, Cd = plant.A, plant.B_u, plant.C_deflection
    n = A.shape[0]
    Ai, bv, ba, bd, br = inner_loop_model(actuator, arc, lag_s)
    k = Ai.shape[0]
    I4 = np.eye(4)
    Ain, Bv, Ba, Bd = np.kron(Ai, I4), np.kron(bv[:, None], I4), np.kron(ba[:, None], I4), np.kron(bd[:, None], I4)
    Br = np.kron(br[:, None], I4)
    E = np.zeros((4, 4 * k))
    E[:, :4] = I4  # F_a out of the inner state
    # v = Cd x' and a = Cd x'' with x' = A x + B F_a (Cd B = 0 for a mechanical realization, kept general)
    Cv_x, Cv_f = Cd @ A, Cd @ B
    Ca_x, Ca_f = Cd @ A @ A, Cd @ A @ B
    top = np.hstack([A, B @ E])
    low_x = Bv @ Cv_x + Ba @ Ca_x
    low_s = Ain + (Bv @ Cv_f + Ba @ Ca_f) @ E
    out = np.empty((len(K), n + 4 * k, n + 4 * k))
    for j, Kj in enumerate(K):
        # F_d = K x; F_d' = K x' = K (A x + B F_a) (zero on the sampled path: b_r = 0)
        out[j] = np.vstack([top, np.hstack([low_x + Bd @ Kj + Br @ Kj @ A, low_s + Br @ Kj @ B @ E])])
    return out


def inner_bandwidth_radps(actuator: ActuatorParams, arc: ArcParams, lag_s: float = 0.0) -> float:
    """The -3 dB bandwidth (rad/s) of the linearized inner loop, desired to actual force, piston blocked.

    With no lag and the nominal theta it is the command filter's ``2 pi command_filter_hz``
    exactly on the sampled path (the force error is not excited by ``F_d``) and unbounded on the
    continuous one (``F_a = F_d`` exactly: ``inf``); a valve lag lowers it.

    Parameters
    ----------
    actuator, arc : ActuatorParams, ArcParams
    lag_s : float
        Servo-valve time constant (s), 0 for none.

    Returns
    -------
    float
        The lowest frequency where ``|F_a / F_d|`` falls to ``1/sqrt(2)`` of its static gain.

    Examples
    --------
    >>> import numpy as np
    >>> sampled = ActuatorParams(command_path="filtered")
    >>> bool(np.isclose(inner_bandwidth_radps(sampled, ArcParams()), 2 * np.pi * 50, rtol=1e-6))
    True
    >>> inner_bandwidth_radps(ActuatorParams(), ArcParams())
    inf
    """
    A, _, _, bd, br = inner_loop_model(actuator, arc, lag_s)
    eye = np.eye(A.shape[0])

    def gain(w: float) -> float:  # F_d = e^{jwt}: F_d' = jw F_d
        return float(abs(np.linalg.solve(1j * w * eye - A, bd + 1j * w * br)[0]))

    g0 = abs(float(np.linalg.solve(-A, bd)[0]))
    level = g0 / np.sqrt(2.0)
    grid = np.logspace(-1, 6, 1401)
    # the grid's gains in one batched solve (the same LAPACK solve per frequency as gain(w))
    rhs = (bd[None, :] + 1j * grid[:, None] * br[None, :])[:, :, None]
    on_grid = np.abs(np.linalg.solve(1j * grid[:, None, None] * eye - A, rhs)[:, 0, 0])
    below = np.flatnonzero(on_grid < level)
    if not len(below):
        return float("inf")
    hi = grid[below[0]]
    lo = grid[max(0, int(np.searchsorted(grid, hi)) - 1)]
    for _ in range(60):  # bisection on the first crossing
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if gain(mid) >= level else (lo, mid)
    return float(0.5 * (lo + hi))


def cascade_check(plant: Realization, gains: np.ndarray, actuator: ActuatorParams, arc: ArcParams,
                  labels: list[str] | None = None) -> dict[str, Any]:
    """Closed-loop eigenvalues of plant + outer gains + inner loop, without and with the datasheet lag.

    Parameters
    ----------
    plant : Realization
        The outer loop's plant (the design states beyond ``plant.A``'s are ignored in ``gains``).
    gains : ndarray (R, 4, >= n)
        Every rule's gain, and any blends to check.
    actuator, arc : ActuatorParams, ArcParams
        The inner loop; the lag checked is ``actuator.datasheet_valve_time_constant_s`` (and
        ``actuator.valve_time_constant_s`` when the simulation uses one).
    labels : list of str, optional
        A name for each gain ("rule 3", "blend 17"), for the message.

    Returns
    -------
    dict
        ``outer_fastest_pole_hz``, ``outer_max_real_per_s``, ``limit_per_s`` (the margin),
        ``inner_bandwidth_hz`` (``None``: unbounded, the continuous path without a lag) and
        ``cases``: for each lag (``no_lag``, ``valve_lag``) the ``lag_s``, ``inner_bandwidth_hz``,
        ``max_real_per_s``, the worst pole's frequency ``worst_pole_hz``, ``where``, ``passed``
        and a ``message`` saying which loop is too fast for which.

    Examples
    --------
    >>> import numpy as np
    >>> from suspension.model.plant import FullCar
    >>> r = cascade_check(FullCar().minimal, np.zeros((1, 4, 14)), ActuatorParams(), ArcParams())
    >>> r["cases"]["no_lag"]["passed"], r["cases"]["valve_lag"]["passed"]
    (True, True)
    """
    n = plant.A.shape[0]
    K = np.asarray(gains, dtype=float)[:, :, :n]
    labels = labels or [f"gain {j + 1}" for j in range(len(K))]
    outer = np.linalg.eigvals(plant.A + plant.B_u @ K)  # (R, n)
    fast = int(np.argmax(np.abs(outer).max(axis=1)))
    fastest = float(np.abs(outer).max())
    outer_re = float(outer.real.max())
    limit = CASCADE_MARGIN * outer_re if outer_re < 0 else 0.0
    path = ("continuous command path" if actuator.command_path == "continuous"
            else f"{actuator.command_filter_hz:g} Hz command filter")
    lags = {"no_lag": 0.0, "valve_lag": actuator.datasheet_valve_time_constant_s}
    if actuator.valve_time_constant_s > 0:
        lags["simulated_valve_lag"] = actuator.valve_time_constant_s
    cases: dict[str, dict[str, Any]] = {}
    for name, lag in lags.items():
        ev = np.linalg.eigvals(cascade_matrices(plant, K, actuator, arc, lag))
        j, i = np.unravel_index(int(np.argmax(ev.real)), ev.shape)
        worst = complex(ev[j, i])
        bw_rad = inner_bandwidth_radps(actuator, arc, lag)
        bw = float(bw_rad / (2 * np.pi)) if np.isfinite(bw_rad) else None  # None: unbounded (F_a = F_d)
        ok = bool(worst.real <= limit)
        lag_text = f"servo-valve lag {lag * 1e3:.3g} ms" if lag > 0 else "no valve lag"
        msg = (f"outer closed loop's fastest pole {fastest / (2 * np.pi):.3g} Hz ({labels[fast]}) against the"
               f" inner loop's {'unbounded' if bw is None else f'{bw:.3g} Hz'} bandwidth ({path}, c1 = {arc.c1:g}/s,"
               f" {lag_text}): cascade max Re {worst.real:+.4g}/s at {abs(worst.imag) / (2 * np.pi):.3g} Hz"
               f" ({labels[j]}), limit {limit:.4g}/s")
        if not ok:
            msg += (": the outer loop is too fast for the inner loop, the cascade is "
                    + ("unstable" if worst.real >= 0 else "too weakly damped")
                    + "; slow the outer design (a pole region: the physical preset sets one, HinfSpec.max_pole_radps)"
                    " or speed up the inner loop (a faster servo valve, a higher ARC gain c1)")
        cases[name] = {"lag_s": lag, "inner_bandwidth_hz": bw, "max_real_per_s": float(worst.real),
                       "worst_pole_hz": abs(worst.imag) / (2 * np.pi), "where": labels[j], "passed": ok,
                       "message": msg}
    return {"outer_fastest_pole_hz": fastest / (2 * np.pi), "outer_max_real_per_s": outer_re,
            "limit_per_s": limit, "inner_bandwidth_hz": cases["no_lag"]["inner_bandwidth_hz"], "cases": cases}
