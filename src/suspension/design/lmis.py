"""Scaling of the design realization and assembly of LMIs (26)-(28), for cvxpy and for numpy."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from suspension.design.spec import DISTURBANCE_SCALE, FORCE_SCALE_N, HinfSpec
from suspension.model.plant import Realization

__all__ = ["sector_vertices", "polytopic_lmi", "polytopic_lmis_numpy", "Scaled", "scale", "NumpyBlocks", "NUMPY_BLOCKS",
           "acceleration_corners", "performance_rows",
           "hinf_lmi", "rattle_lmi", "force_lmi", "region_lmi", "congruence_normalized", "lmis_numpy"]

# --------------------------------------------------------------------------------- scaling
@dataclass(frozen=True)
class Scaled:
    """The design realization in the solver's units (:func:`scale`): states balanced, forces in kN.

    Attributes
    ----------
    A, B, E : ndarray
        State, control (per kN) and disturbance (divided by ``sqrt(t0)``) matrices, scaled states.
    C_acc, D_acc : ndarray (4, n), (4, 4)
        Corner accelerations from the scaled state and control.
    C_defl : ndarray (4, n)
        Corner deflections from the scaled state.
    S : ndarray (n, n)
        ``x = S x_scaled``.
    su : float
        ``u = su u_scaled`` (N per solver unit).
    t0 : float
        The solver's ``t`` is ``gamma^2 / (4 t0)``.
    """

    A: np.ndarray
    B: np.ndarray
    E: np.ndarray
    C_acc: np.ndarray
    D_acc: np.ndarray
    C_defl: np.ndarray
    S: np.ndarray  # x = S x_scaled
    su: float  # u = su u_scaled
    t0: float  # the solver's t is gamma^2/(4 t0); E is divided by sqrt(t0)


def scale(r: Realization) -> Scaled:
    """Balance the states by the disturbance Gramian of the (stable) passive design model.

    Parameters
    ----------
    r : Realization
        The design realization (``FullCar.design``), stable with no control.

    Returns
    -------
    Scaled

    Examples
    --------
    >>> from suspension.design import preset_spec
    >>> from suspension.design.lmis import scale
    >>> from suspension.model.params import VehicleParams
    >>> from suspension.model.plant import FullCar
    >>> spec = preset_spec("paper")
    >>> sc = scale(FullCar(VehicleParams()).design(spec.road_filter_rad_s))
    >>> import numpy as np
    >>> r = FullCar(VehicleParams()).design(spec.road_filter_rad_s)
    >>> bool(np.allclose(sc.S @ sc.A @ np.linalg.inv(sc.S), r.A)), sc.su
    (True, 1000.0)
    """
    W = sla.solve_continuous_lyapunov(r.A, -r.B_w @ r.B_w.T)
    s = np.sqrt(np.clip(np.diag(W), 1e-16, None))
    S = np.diag(s)
    Si = np.diag(1 / s)
    su = FORCE_SCALE_N
    t0 = DISTURBANCE_SCALE
    return Scaled(Si @ r.A @ S, Si @ r.B_u * su, Si @ r.B_w / np.sqrt(t0), r.C_accel @ S,
                   r.D_accel * su, r.C_deflection @ S, S, su, t0)


# --------------------------------------------------------------------------------- assembly
class NumpyBlocks:
    """``xp`` for numpy assembly: ``bmat`` as ``np.block`` (np.bmat would return np.matrix).

    Examples
    --------
    >>> import numpy as np
    >>> NUMPY_BLOCKS.bmat([[np.eye(1), np.zeros((1, 1))]]).shape
    (1, 2)
    """

    bmat = staticmethod(np.block)


NUMPY_BLOCKS = NumpyBlocks()


def acceleration_corners(spec: HinfSpec, lam: np.ndarray) -> np.ndarray:
    """Which corners of a rule have an acceleration performance row.

    Every corner whose premise weights the acceleration (``lambda_i = 1``), but in the two-gain
    form (``spec.rule_form``) only the comfort rule's (every ``lambda_i = 1``): there a rule that
    holds a clearance corner is certified for stability and the invariant set only, since its
    gains are given, not minimized.

    Parameters
    ----------
    spec : HinfSpec
    lam : ndarray (4,)
        The rule's premises per corner.

    Returns
    -------
    ndarray (4,) of bool

    Examples
    --------
    >>> import numpy as np
    >>> from suspension.design import preset_spec
    >>> acceleration_corners(preset_spec("paper"), np.array([1, 1, 0, 0])).tolist()
    [True, True, False, False]
    >>> acceleration_corners(preset_spec("clearance"), np.array([1, 1, 0, 0])).tolist()
    [False, False, False, False]
    """
    lam = np.asarray(lam)
    on = lam == 1
    if spec.rule_form in ("two-gain", "whole-car") and not np.all(on):
        return np.zeros(4, dtype=bool)
    return on


def performance_rows(sc: Scaled, spec: HinfSpec, lam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Performance rows of one rule: corner acceleration where lambda = 1; where lambda = 0 the
    weighted deflection (per-rule Q) or no row at all (common Q, where the deflection bound is a
    property of Q alone and the LMI is the stability/saturation one).

    Parameters
    ----------
    sc : Scaled
    spec : HinfSpec
    lam : ndarray (4,)
        The rule's premises per corner, 1 (acceleration) or 0 (deflection).

    Returns
    -------
    (ndarray (4, n), ndarray (4, 4))
        The rows' state and control parts.

    Examples
    --------
    >>> from suspension.design import preset_spec
    >>> from suspension.design.lmis import scale
    >>> from suspension.model.params import VehicleParams
    >>> from suspension.model.plant import FullCar
    >>> spec = preset_spec("paper")
    >>> sc = scale(FullCar(VehicleParams()).design(spec.road_filter_rad_s))
    >>> import numpy as np
    >>> rc, rd = performance_rows(sc, spec, np.array([1.0, 1.0, 0.0, 0.0]))
    >>> bool(np.array_equal(rc[0], sc.C_acc[0])), bool(np.all(rd[2:] == 0))
    (True, True)
    """
    wd = 0.0 if spec.common_lyapunov else spec.deflection_weight_per_s2
    acc = acceleration_corners(spec, lam)[:, None]
    rc = np.where(acc, sc.C_acc, wd * sc.C_defl)
    rd = np.where(acc, sc.D_acc, 0.0)
    return rc, rd


def hinf_lmi(xp, sc: Scaled, spec: HinfSpec, AQ, Q, Y, t, psiQ):
    """LMI (26) for one performance row ``psiQ = psi Q`` (1 x n); ``t`` is gamma^2/(4 t0).

    Parameters
    ----------
    xp : module or NumpyBlocks
        ``cvxpy`` (variables) or :data:`NUMPY_BLOCKS` (numbers): whatever has ``bmat``.
    sc : Scaled
    spec : HinfSpec
    AQ, Q, Y : ndarray or cvxpy expression
        ``A Q``, the Lyapunov matrix (n, n) and ``Y = K Q`` (4, n).
    t : float or cvxpy variable
    psiQ : ndarray (1, n)

    Returns
    -------
    ndarray or cvxpy expression
        The symmetric (n + 9) x (n + 9) block matrix that must be negative definite.

    Examples
    --------
    >>> from suspension.design import preset_spec
    >>> from suspension.design.lmis import scale
    >>> from suspension.model.params import VehicleParams
    >>> from suspension.model.plant import FullCar
    >>> spec = preset_spec("paper")
    >>> sc = scale(FullCar(VehicleParams()).design(spec.road_filter_rad_s))
    >>> import numpy as np
    >>> Q, Y = np.eye(18), np.zeros((4, 18))
    >>> hinf_lmi(NUMPY_BLOCKS, sc, spec, sc.A @ Q, Q, Y, 1.0, sc.C_acc[:1] @ Q).shape
    (27, 27)
    """
    eps, kap = spec.epsilon, spec.kappa * sc.su ** 2  # kappa rescaled to kN
    c = 0.5 * (1 + eps)
    BY = sc.B @ Y
    top = AQ + AQ.T + c * (BY + BY.T) + sc.B @ sc.B.T / kap
    z = np.zeros
    return xp.bmat([
        [top, Y.T, psiQ.T, sc.E],
        [Y, -(2 / (1 - eps)) ** 2 / kap * np.eye(4), z((4, 1)), z((4, 4))],
        [psiQ, z((1, 4)), -np.eye(1), z((1, 4))],
        [sc.E.T, z((4, 4)), z((4, 1)), -t * np.eye(4)],
    ])


def sector_vertices(epsilon: float) -> np.ndarray:
    """The vertices of the saturation sector: each corner's force scaled by ``theta_i`` in
    ``{epsilon, 1}``, (16, 4). A saturated force ``sat(u_i) = theta_i u_i`` with ``theta_i`` in
    ``[epsilon, 1]`` (while ``|u_i| <= F_max / epsilon``) lies in their convex hull.

    Parameters
    ----------
    epsilon : float
        The sector's lower end, in (0, 1).

    Returns
    -------
    ndarray (16, 4)

    Examples
    --------
    >>> sector_vertices(0.9)[[0, -1]].tolist()
    [[0.9, 0.9, 0.9, 0.9], [1.0, 1.0, 1.0, 1.0]]
    """
    import itertools

    return np.array(list(itertools.product((epsilon, 1.0), repeat=4)))


def polytopic_lmi(xp, sc: Scaled, AQ, Q, Y, theta: np.ndarray, t, rows: bool):
    """The bounded-real LMI of one rule at one sector vertex, with one Lyapunov matrix ``Q``:

    ``[[He(A Q + B Theta Y), E, Q psi'], [E', -t I, 0], [psi Q, 0, -I]] < 0``,
    ``psi Q = C_acc Q + D_acc Theta Y`` the four corner accelerations (``rows``; none otherwise).

    It holds at every vertex of the sector (:func:`sector_vertices`) for a rule's fixed gain
    (``Y = K Q``) iff it holds for every saturation in the sector (the matrix is affine in
    ``Theta``), so ``V = x' Q^-1 x`` then decreases with ``V' <= t0 t |w|^2 - |psi x|^2``: with no
    Lemma-2 bound in it, less conservative than (26) for a gain that was not made by these LMIs.

    Parameters
    ----------
    xp : module or NumpyBlocks
        ``cvxpy`` (variables) or :data:`NUMPY_BLOCKS` (numbers).
    sc : Scaled
    AQ, Q, Y : ndarray or cvxpy expression
        ``A Q``, the Lyapunov matrix (n, n) and ``Y = K Q`` (4, n).
    theta : ndarray (4,)
        The vertex.
    t : float or cvxpy variable
        ``gamma^2 / (4 t0)``.
    rows : bool
        With the acceleration rows (the comfort rule) or without (stability and the invariant set).

    Returns
    -------
    ndarray or cvxpy expression
        Symmetric, (n + 8) x (n + 8) with rows, (n + 4) without.

    Examples
    --------
    >>> from suspension.model.plant import FullCar
    >>> sc = scale(FullCar().design(0.69))
    >>> Q = np.eye(18)
    >>> polytopic_lmi(NUMPY_BLOCKS, sc, sc.A @ Q, Q, np.zeros((4, 18)), np.ones(4), 1.0, True).shape
    (26, 26)
    """
    M = AQ + sc.B @ (np.diag(theta) @ Y)
    top = M + M.T
    z = np.zeros
    if not rows:
        return xp.bmat([[top, sc.E], [sc.E.T, -t * np.eye(4)]])
    psiQ = sc.C_acc @ Q + sc.D_acc @ (np.diag(theta) @ Y)
    return xp.bmat([[top, sc.E, psiQ.T], [sc.E.T, -t * np.eye(4), z((4, 4))], [psiQ, z((4, 4)), -np.eye(4)]])


def rattle_lmi(xp, sc: Scaled, spec: HinfSpec, Q, i: int, rho: float):
    """LMI (27), congruence-scaled by diag(1, 1/delta): ``[[-1, sqrt(rho)/delta phi Q], [., -Q]]``.

    Parameters
    ----------
    xp : module or NumpyBlocks
        As for :func:`hinf_lmi`.
    sc : Scaled
    spec : HinfSpec
    Q : ndarray (n, n) or cvxpy variable
    i : int
        The corner (0-3: FR, FL, RR, RL).
    rho : float
        The level of the invariant set.

    Returns
    -------
    ndarray or cvxpy expression
        (n + 1) x (n + 1), negative semidefinite when corner ``i``'s rattle bound holds.

    Examples
    --------
    >>> from suspension.design import preset_spec
    >>> from suspension.design.lmis import scale
    >>> from suspension.model.params import VehicleParams
    >>> from suspension.model.plant import FullCar
    >>> spec = preset_spec("paper")
    >>> sc = scale(FullCar(VehicleParams()).design(spec.road_filter_rad_s))
    >>> import numpy as np
    >>> rattle_lmi(NUMPY_BLOCKS, sc, spec, np.eye(18), 0, spec.rho).shape
    (19, 19)
    """
    a = np.sqrt(rho) / spec.delta_m * (sc.C_defl[i:i + 1] @ Q)
    return xp.bmat([[-np.eye(1), a], [a.T, -Q]])


def force_lmi(xp, sc: Scaled, spec: HinfSpec, Q, Y, i: int, rho: float):
    """LMI (28), congruence-scaled by diag(1, 1/sigma): ``[[-1, sqrt(rho)/sigma Y_i], [., -Q]]``.

    Parameters
    ----------
    xp : module or NumpyBlocks
        As for :func:`hinf_lmi`.
    sc : Scaled
    spec : HinfSpec
    Q, Y : ndarray or cvxpy variables
        (n, n) and (4, n).
    i : int
        The corner (0-3).
    rho : float

    Returns
    -------
    ndarray or cvxpy expression
        (n + 1) x (n + 1), negative semidefinite when corner ``i``'s force bound holds.

    Examples
    --------
    >>> from suspension.design import preset_spec
    >>> from suspension.design.lmis import scale
    >>> from suspension.model.params import VehicleParams
    >>> from suspension.model.plant import FullCar
    >>> spec = preset_spec("paper")
    >>> sc = scale(FullCar(VehicleParams()).design(spec.road_filter_rad_s))
    >>> import numpy as np
    >>> L = force_lmi(NUMPY_BLOCKS, sc, spec, np.eye(18), np.zeros((4, 18)), 0, spec.rho)
    >>> float(np.linalg.eigvalsh(L).max())  # no gain, no force: the bound holds with room
    -1.0
    """
    a = np.sqrt(rho) / (spec.sigma_n / sc.su) * Y[i:i + 1]
    return xp.bmat([[-np.eye(1), a], [a.T, -Q]])


def region_lmi(xp, sc: Scaled, AQ, Q, Y, radius: float):
    """The disk pole region ``|s| < radius`` of ``A + B K`` (Chilali & Gahinet 1996, a disk centred
    at 0): ``[[-r Q, A Q + B Y], [., -r Q]] < 0``. Affine in Q and Y, so with a common Q every convex
    blend of gains that satisfy it does too (B is the same for every rule: no cross terms).

    Parameters
    ----------
    xp : module or NumpyBlocks
        ``cvxpy`` or :data:`NUMPY_BLOCKS`.
    sc : Scaled
    AQ, Q, Y
        ``A Q`` (scaled), the Lyapunov matrix and ``K Q`` of one rule (variables or arrays).
    radius : float
        rad/s (the scaling is a similarity: eigenvalues are the SI ones).

    Returns
    -------
    The block matrix (2n x 2n).

    Examples
    --------
    >>> import numpy as np
    >>> from suspension.model.plant import FullCar
    >>> sc = scale(FullCar().design(0.69))
    >>> Q = np.eye(18); L = region_lmi(NUMPY_BLOCKS, sc, sc.A @ Q, Q, np.zeros((4, 18)), 1e4)
    >>> L.shape
    (36, 36)
    """
    M = AQ + sc.B @ Y
    return xp.bmat([[-radius * Q, M], [M.T, -radius * Q]])


def congruence_normalized(L: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """``T' L T`` with ``T = diag(1, Q^-1/2)`` for an LMI ``[[-1, a], [a', -Q]]``: same inertia
    (Sylvester), and the largest eigenvalue becomes ``|a Q^-1/2| - 1``, free of Q's scale.

    Parameters
    ----------
    L : ndarray (n + 1, n + 1)
        ``[[-1, a], [a', -Q]]`` (:func:`rattle_lmi`, :func:`force_lmi` on numbers).
    Q : ndarray (n, n)
        Positive definite.

    Returns
    -------
    ndarray
        ``T' L T``.

    Examples
    --------
    >>> import numpy as np
    >>> a, Q = np.array([[0.6, 0.8]]), 4.0 * np.eye(2)   # |a Q^-1/2| = 1 / 2
    >>> L = np.block([[-np.eye(1), a], [a.T, -Q]])
    >>> round(float(np.linalg.eigvalsh(congruence_normalized(L, Q)).max()), 12)
    -0.5
    """
    w, V = np.linalg.eigh(Q)
    T = np.eye(L.shape[0])
    T[1:, 1:] = V @ np.diag(w ** -0.5) @ V.T
    return T.T @ L @ T


def polytopic_lmis_numpy(sc: Scaled, spec: HinfSpec, rules: np.ndarray, Q: np.ndarray, Ys: np.ndarray,
                         ts: np.ndarray, rho: float):
    """Every LMI of a design certified with the polytopic sector (:func:`polytopic_lmi`): for each
    rule whose gain differs from an earlier rule's, at every sector vertex (without performance rows:
    the comfort rule's H-inf bound is its own, ``Design.gamma_joint``), then (27) and (28) for every
    corner and every distinct gain row.

    Parameters
    ----------
    sc : Scaled
    spec : HinfSpec
    rules : ndarray (R, 4)
    Q : ndarray (n, n)
        The common Lyapunov matrix (scaled).
    Ys : ndarray (R, 4, n)
    ts : ndarray (R,)
    rho : float

    Returns
    -------
    list of (str, ndarray)
        Each must be negative definite.

    Examples
    --------
    The shipped balanced design's LMIs, as its certificate rebuilds them:

    >>> from suspension import Config
    >>> from suspension.design import DesignCache, preset_spec
    >>> d = DesignCache.from_environment().get_or_solve(Config().vehicle, preset_spec("balanced"))
    >>> sc = scale(d.realization)
    >>> Q = np.linalg.inv(sc.S @ d.lyapunov @ sc.S)  # x~ = S^-1 x, P~ = S P S
    >>> Ys = np.array([K @ sc.S / sc.su @ Q for K in d.gains])
    >>> ts = d.rule_gammas ** 2 / (4 * sc.t0)
    >>> lmis = polytopic_lmis_numpy(sc, d.spec, np.array(d.spec.rules, float), Q, Ys, ts, d.rho)
    >>> all(np.linalg.eigvalsh(M).max() < 0 for _, M in lmis)
    True
    """
    out = []
    AQ = sc.A @ Q
    seen: set[bytes] = set()
    for j in range(len(rules)):
        key = np.round(Ys[j], 12).tobytes()
        if key in seen:
            continue
        seen.add(key)
        rows = False  # as solve.blend_lyapunov_polytopic: stability and the invariant set only
        for v, theta in enumerate(sector_vertices(spec.epsilon)):
            out.append((f"(26p) rule {j + 1} vertex {v + 1}",
                        polytopic_lmi(NUMPY_BLOCKS, sc, AQ, Q, Ys[j], theta, ts[j], rows)))
    for i in range(4):
        out.append((f"(27) corner {i + 1}", congruence_normalized(rattle_lmi(NUMPY_BLOCKS, sc, spec, Q, i, rho), Q)))
    seen.clear()
    for j in range(len(rules)):
        for i in range(4):
            key = np.round(Ys[j][i], 12).tobytes()
            if key in seen:
                continue
            seen.add(key)
            out.append((f"(28) rule {j + 1} corner {i + 1}",
                        congruence_normalized(force_lmi(NUMPY_BLOCKS, sc, spec, Q, Ys[j], i, rho), Q)))
    return out


def lmis_numpy(sc: Scaled, spec: HinfSpec, rules: np.ndarray, Qs: list[np.ndarray],
                Ys: np.ndarray, ts: np.ndarray, rho: float):
    """Every LMI (26)-(28) of every rule and corner, as (label, matrix): 192 in all. (27) and (28)
    come congruence-normalized (:func:`congruence_normalized`). The pole region's LMIs are
    :func:`region_lmi` (checked apart by the certificate).

    Parameters
    ----------
    sc : Scaled
    spec : HinfSpec
    rules : ndarray (R, 4)
    Qs : list of ndarray
        One common Q, or one per rule.
    Ys : ndarray (R, 4, n)
    ts : ndarray (R,)
        Each rule's level gamma_j^2 / (4 t0).
    rho : float

    Returns
    -------
    list of (str, ndarray)
        ``("(26) rule 1 corner 1", matrix)``, ...: each must be negative definite.

    Examples
    --------
    >>> from suspension.design import preset_spec
    >>> from suspension.design.lmis import scale
    >>> from suspension.model.params import VehicleParams
    >>> from suspension.model.plant import FullCar
    >>> spec = preset_spec("paper")
    >>> sc = scale(FullCar(VehicleParams()).design(spec.road_filter_rad_s))
    >>> import numpy as np
    >>> rules = np.array(spec.rules, dtype=float)
    >>> lmis = lmis_numpy(sc, spec, rules, [np.eye(18)], np.zeros((16, 4, 18)), np.ones(16), spec.rho)
    >>> len(lmis), lmis[0][0], lmis[-1][0]
    (192, '(26) rule 1 corner 1', '(28) rule 16 corner 4')
    """
    out = []
    for j, lam in enumerate(rules):
        Q = Qs[0] if len(Qs) == 1 else Qs[j]
        rc, rd = performance_rows(sc, spec, lam)
        AQ = sc.A @ Q
        for i in range(4):
            psiQ = rc[i:i + 1] @ Q + rd[i:i + 1] @ Ys[j]
            out.append((f"(26) rule {j + 1} corner {i + 1}",
                        hinf_lmi(NUMPY_BLOCKS, sc, spec, AQ, Q, Ys[j], ts[j], psiQ)))
        for i in range(4):
            if lam[i] == 0 or len(Qs) == 1:  # with a common Q every corner's rattle bound binds
                out.append((f"(27) rule {j + 1} corner {i + 1}",
                            congruence_normalized(rattle_lmi(NUMPY_BLOCKS, sc, spec, Q, i, rho), Q)))
        for i in range(4):
            out.append((f"(28) rule {j + 1} corner {i + 1}",
                        congruence_normalized(force_lmi(NUMPY_BLOCKS, sc, spec, Q, Ys[j], i, rho), Q)))
    return out
