"""The linear 7-DoF full car of the paper's Section 2, its realizations and its corner maps.

Coordinates are deviations from the static equilibrium (gravity is balanced by the static spring
and tyre forces, which only matter for tyre lift-off). Generalized coordinates
``q = [heave z, pitch theta, roll phi, z_u FR, z_u FL, z_u RR, z_u RL]`` (m, rad), up, nose up and
left side up positive. The sprung corner displacement is ``y_s = T @ [z, theta, phi]`` with rows
``[1, l_a, l_c]``, ``l_a = [a, a, -b, -b]``, ``l_c = [-c, d, -c, d]`` (eq. 1, small angles).

Realizations
------------
``minimal``  14 states ``x = [q, q']``, inputs the four actuator forces ``u`` and the road
             displacement ``y0``: the realization used for simulation (stabilizable; the passive
             car is stable).
``corner``   the paper's eq. (8)-(10): 16 states ``[y_s - y_u, y_s', y_u - y0, y_u']`` driven by the
             road *velocity*. Kept for reference only: it has a double eigenvalue at 0 that no input
             moves (see :func:`pbh_uncontrollable_modes`), so the strict LMI (26) cannot hold on it.
``design``   14 states plus a stable road-shaping filter ``z0' = -alpha z0 + w`` per corner (18
             states), disturbance ``w``. With ``z0 = y0`` and ``w = y0' + alpha y0`` it is exact for any
             road, so an H-infinity gain from ``w`` is a gain from (filtered) road velocity.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from suspension.exceptions import ParameterError, SimulationError
from suspension.model.params import CORNERS, VehicleParams
from suspension.validation import check_array, check_number, check_type

__all__ = ["CORNERS", "FullCar", "Realization", "pbh_uncontrollable_modes", "modes", "mode_label",
           "WHEEL_PATTERNS", "WHEEL_SHARE_FOR_AXLE"]

BODY_DOF = ("heave", "pitch", "roll")


@dataclass(frozen=True)
class Realization:
    """A linear state-space model ``x' = A x + B_u u + B_w w`` with named corner maps.

    Every output map is a pair ``(C, D_u)`` (and ``D_w`` where the disturbance feeds through):
    ``accel`` the sprung corner accelerations, ``deflection`` y_s - y_u, ``tyre_deflection``
    y_u - y0, each with a last axis of four corners FR, FL, RR, RL.

    Attributes
    ----------
    name : str
        ``"minimal"`` (14 states), ``"corner"`` (16, the paper's eq. (8)-(10)) or ``"design"`` (18).
    A : ndarray
        (n, n) state matrix, 1/s.
    B_u : ndarray
        (n, 4) input matrix of the actuator forces (N), one column per corner.
    B_w : ndarray
        (n, 4) input matrix of the disturbance ``disturbance`` names (road displacement in m,
        road velocity in m/s, or the road filter's input).
    states : tuple of str
        The n state names, each with its unit (``heave_m``, ``pitch_rate_radps`` ...).
    disturbance : tuple of str
        The four disturbance names, with units.
    C_accel : ndarray
        (4, n) sprung-mass corner accelerations (m/s^2) from the state.
    D_accel : ndarray
        (4, 4) their feedthrough from the forces, m/s^2 per N.
    C_deflection : ndarray
        (4, n) suspension deflections ``y_s - y_u`` (m).
    C_tyre : ndarray
        (4, n) tyre deflections ``y_u - y0`` (m), the state part.
    D_tyre_w : ndarray
        (4, 4) the tyre deflections' feedthrough from the disturbance.

    Examples
    --------
    >>> r = FullCar().minimal
    >>> r.name, r.n_states, r.states[0], r.disturbance[0]
    ('minimal', 14, 'heave_m', 'road_FR_m')
    """

    name: str
    A: np.ndarray
    B_u: np.ndarray
    B_w: np.ndarray
    states: tuple[str, ...]
    disturbance: tuple[str, ...]
    C_accel: np.ndarray
    D_accel: np.ndarray
    C_deflection: np.ndarray
    C_tyre: np.ndarray
    D_tyre_w: np.ndarray

    @property
    def n_states(self) -> int:
        return self.A.shape[0]


class FullCar:
    """Matrices of the linear full car built from :class:`VehicleParams`.

    Parameters
    ----------
    params : VehicleParams, optional
        The car; default the paper's Table 2.

    Examples
    --------
    >>> car = FullCar()
    >>> car.T.shape, car.minimal.A.shape, car.design(1.0).A.shape
    ((4, 3), (14, 14), (18, 18))
    """

    def __init__(self, params: VehicleParams | None = None) -> None:
        self.params = VehicleParams() if params is None else check_type("params", params, VehicleParams)
        p = self.params
        self.l_a = np.array([p.a_m, p.a_m, -p.b_m, -p.b_m])
        self.l_c = np.array([-p.c_m, p.d_m, -p.c_m, p.d_m])
        self.T = np.column_stack([np.ones(4), self.l_a, self.l_c])  # corner displacement map (4x3)
        self.body_inertia = np.array([p.sprung_mass_kg, p.pitch_inertia_kgm2, p.roll_inertia_kgm2])
        self.m_u = np.array([p.unsprung_front_kg] * 2 + [p.unsprung_rear_kg] * 2)
        self.k_s = np.array([p.spring_front_npm] * 2 + [p.spring_rear_npm] * 2)
        self.c_s = np.array([p.damper_front_nspm] * 2 + [p.damper_rear_nspm] * 2)
        self.k_t = np.array([p.tyre_front_npm] * 2 + [p.tyre_rear_npm] * 2)
        # Corner mobility: sprung corner-i acceleration per unit upward force at corner j.
        self.mobility = self.T @ np.diag(1.0 / self.body_inertia) @ self.T.T
        # Deflection d = D q, D = [T, -I]; actuator and suspension forces act as D^T f.
        self.D = np.hstack([self.T, -np.eye(4)])
        self.M = np.diag(np.concatenate([self.body_inertia, self.m_u]))
        self.K = self.D.T @ np.diag(self.k_s) @ self.D + np.diag(np.r_[np.zeros(3), self.k_t])
        self.C = self.D.T @ np.diag(self.c_s) @ self.D
        self.E_road = np.vstack([np.zeros((3, 4)), np.diag(self.k_t)])  # tyre force k_t y0

    # ----------------------------------------------------------------- static state
    @cached_property
    def static_deflection(self) -> np.ndarray:
        """Static generalized displacement under gravity (7,), from the unloaded springs."""
        p = self.params
        weight = -p.gravity_mps2 * np.r_[p.sprung_mass_kg, 0.0, 0.0, self.m_u]
        return np.linalg.solve(self.K, weight)

    @cached_property
    def static_tyre_load_n(self) -> np.ndarray:
        """Static tyre loads (4,), N, positive in compression; they sum to the total weight."""
        return -self.k_t * self.static_deflection[3:]

    @cached_property
    def static_suspension_force_n(self) -> np.ndarray:
        """Static spring forces carrying the body at each corner (4,), N."""
        return -self.k_s * (self.D @ self.static_deflection)

    # ----------------------------------------------------------------- realizations
    @cached_property
    def minimal(self) -> Realization:
        """14 states ``[q, q']``, disturbance the road displacement y0 (4)."""
        Minv = np.diag(1.0 / np.diag(self.M))
        A = np.block([[np.zeros((7, 7)), np.eye(7)], [-Minv @ self.K, -Minv @ self.C]])
        B_u = np.vstack([np.zeros((7, 4)), Minv @ self.D.T])
        B_w = np.vstack([np.zeros((7, 4)), Minv @ self.E_road])
        # Sprung corner accelerations: T @ (body rows of q'').
        C_accel = self.T @ A[7:10, :]
        D_accel = self.T @ B_u[7:10, :]
        C_defl = np.hstack([self.D, np.zeros((4, 7))])
        C_tyre = np.hstack([np.zeros((4, 3)), np.eye(4), np.zeros((4, 7))])
        states = ("heave_m", "pitch_rad", "roll_rad", *(f"wheel_{c}_m" for c in CORNERS),
                  "heave_rate_mps", "pitch_rate_radps", "roll_rate_radps",
                  *(f"wheel_rate_{c}_mps" for c in CORNERS))
        return Realization("minimal", A, B_u, B_w, states, tuple(f"road_{c}_m" for c in CORNERS),
                           C_accel, D_accel, C_defl, C_tyre, -np.eye(4))

    @cached_property
    def corner(self) -> Realization:
        """The paper's 16-state corner form, eq. (8)-(10), disturbance road velocity (physics signs)."""
        G = self.mobility
        Ks, Cs, Kt = np.diag(self.k_s), np.diag(self.c_s), np.diag(self.k_t)
        Mu_inv = np.diag(1.0 / self.m_u)
        Z, eye = np.zeros((4, 4)), np.eye(4)
        # X = [d, ys', yt = y_u - y0, yu']; body corner force f = -Ks d - Cs (ys' - yu') + u.
        A = np.block([
            [Z, eye, Z, -eye],
            [-G @ Ks, -G @ Cs, Z, G @ Cs],
            [Z, Z, Z, eye],
            [Mu_inv @ Ks, Mu_inv @ Cs, -Mu_inv @ Kt, -Mu_inv @ Cs],
        ])
        B_u = np.vstack([Z, G, Z, -Mu_inv])
        B_w = np.vstack([Z, Z, -eye, Z])
        C_accel = A[4:8, :]
        states = tuple(f"deflection_{c}_m" for c in CORNERS) + tuple(
            f"body_vel_{c}_mps" for c in CORNERS) + tuple(
            f"tyre_deflection_{c}_m" for c in CORNERS) + tuple(f"wheel_vel_{c}_mps" for c in CORNERS)
        C_defl = np.hstack([eye, Z, Z, Z])
        C_tyre = np.hstack([Z, Z, eye, Z])
        return Realization("corner", A, B_u, B_w, states, tuple(f"road_vel_{c}_mps" for c in CORNERS),
                           C_accel, G, C_defl, C_tyre, np.zeros((4, 4)))

    def design(self, road_filter_rad_s: float) -> Realization:
        """18 states: :attr:`minimal` plus road states ``z0' = -alpha z0 + w`` (alpha > 0).

        Parameters
        ----------
        road_filter_rad_s : float
            ``alpha`` (rad/s) of the road-shaping filter, > 0.

        Returns
        -------
        Realization
            The LMI design model; the disturbance ``w`` (m/s) drives the filters.

        Raises
        ------
        ParameterError
            ``road_filter_rad_s`` not a finite number > 0 (a ``ValueError``).
        """
        road_filter_rad_s = check_number("road_filter_rad_s", road_filter_rad_s, lo=0.0, unit="rad/s")
        m = self.minimal
        alpha = road_filter_rad_s
        A = np.block([[m.A, m.B_w], [np.zeros((4, 14)), -alpha * np.eye(4)]])
        B_u = np.vstack([m.B_u, np.zeros((4, 4))])
        B_w = np.vstack([np.zeros((14, 4)), np.eye(4)])
        pad = np.zeros((4, 4))
        return Realization(
            "design", A, B_u, B_w, m.states + tuple(f"road_{c}_m" for c in CORNERS),
            tuple(f"w_{c}_mps" for c in CORNERS),
            np.hstack([m.C_accel, pad]), m.D_accel, np.hstack([m.C_deflection, pad]),
            np.hstack([m.C_tyre, -np.eye(4)]), pad)

    # ----------------------------------------------------------------- export
    def to_statespace(self):  # -> control.StateSpace
        """The minimal realization as a named ``control.StateSpace``.

        Inputs: ``force_<C>`` (N) then ``road_<C>`` (m). Outputs: ``body_accel_<C>`` (m/s^2),
        ``deflection_<C>`` (m), ``tyre_deflection_<C>`` (m), ``tyre_load_<C>`` (dynamic part, N),
        ``heave_accel`` (m/s^2), ``pitch_accel``, ``roll_accel`` (rad/s^2).

        Returns
        -------
        control.StateSpace
            Named states, inputs and outputs (python-control, imported only here).
        """
        import control  # optional dependency for interop, imported lazily

        m = self.minimal
        n = m.n_states
        C = np.vstack([m.C_accel, m.C_deflection, m.C_tyre, -np.diag(self.k_t) @ m.C_tyre,
                       m.A[7:10, :]])
        D = np.vstack([
            np.hstack([m.D_accel, np.zeros((4, 4))]),
            np.zeros((4, 8)),
            np.hstack([np.zeros((4, 4)), m.D_tyre_w]),
            np.hstack([np.zeros((4, 4)), -np.diag(self.k_t) @ m.D_tyre_w]),
            np.hstack([m.B_u[7:10, :], np.zeros((3, 4))]),
        ])
        outputs = ([f"body_accel_{c}" for c in CORNERS] + [f"deflection_{c}" for c in CORNERS]
                   + [f"tyre_deflection_{c}" for c in CORNERS] + [f"tyre_load_{c}" for c in CORNERS]
                   + ["heave_accel", "pitch_accel", "roll_accel"])
        inputs = [f"force_{c}" for c in CORNERS] + [f"road_{c}" for c in CORNERS]
        assert C.shape == (len(outputs), n)
        return control.ss(m.A, np.hstack([m.B_u, m.B_w]), C, D, states=list(m.states),
                          inputs=inputs, outputs=outputs, name="full_car")


def pbh_uncontrollable_modes(A: np.ndarray, B: np.ndarray, tol: float = 1e-9) -> list[complex]:
    """Eigenvalues of A with Re >= 0 where the PBH rank of ``[A - lambda I, B]`` drops.

    An empty list means the pair is stabilizable.

    Parameters
    ----------
    A, B : ndarray
        The pair (n, n) and (n, m).
    tol : float
        Relative tolerance on the smallest singular value of ``[A - lambda I, B]``.

    Returns
    -------
    list of complex

    Raises
    ------
    ParameterError
        ``A`` not a square real array, or ``B`` without one row per state.

    Examples
    --------
    >>> pbh_uncontrollable_modes(FullCar().minimal.A, FullCar().minimal.B_u)
    []
    >>> len(pbh_uncontrollable_modes(FullCar().corner.A, FullCar().corner.B_u))  # the paper's form
    2
    """
    A = check_array("A", A, ndim=2)
    n = A.shape[0]
    if A.shape != (n, n) or n == 0:
        raise ParameterError(f"A of shape {A.shape}: must be square (n, n), n >= 1")
    B = check_array("B", B, shape=(n, None))
    bad: list[complex] = []
    scale = max(1.0, float(np.abs(A).max()))
    for lam in np.linalg.eigvals(A):
        if lam.real < -1e-8 * scale:  # a numerically split double zero lands at +-1e-7
            continue
        M = np.hstack([A - lam * np.eye(n), B])
        s = np.linalg.svd(M, compute_uv=False)
        if s[-1] <= tol * max(1.0, s[0]):
            bad.append(complex(lam))
    return bad


#: Four-wheel patterns (FR, FL, RR, RL signs) of the mass-weighted wheel motion, orthogonal.
WHEEL_PATTERNS = {"in phase": np.array([1.0, 1.0, 1.0, 1.0]), "front/rear": np.array([1.0, 1.0, -1.0, -1.0]),
                  "left/right": np.array([1.0, -1.0, 1.0, -1.0]), "warp": np.array([1.0, -1.0, -1.0, 1.0])}


WHEEL_SHARE_FOR_AXLE = 0.75  # an axle (or one wheel) holding this much of the wheel energy names the mode


def mode_label(car: FullCar, shape: np.ndarray) -> tuple[str, float]:
    """The dominant motion of one mode shape and the share of the mode's kinetic energy it holds.

    The kinetic energy of a mode (``|q_i|^2 M_ii`` for the 7 coordinates) is split into the body's
    heave, pitch and roll and the wheels' motion. A mode whose body energy exceeds its wheel energy
    is named by the larger of heave, pitch and roll. A wheel mode is named by where its wheel energy
    is: ``wheel hop FR`` (one wheel holds at least :data:`WHEEL_SHARE_FOR_AXLE` of it), ``wheel
    hop front, in phase`` / ``wheel hop rear, left/right`` ... (one axle holds it), or, when both
    axles move, ``wheel hop, <pattern>`` with the four-wheel pattern holding most of it: ``in phase``
    (all four together), ``front/rear`` (front against rear), ``left/right`` (left against right) or ``warp`` (FR and RL
    against FL and RR). The patterns are mass-weighted and orthonormal, so their shares add up to
    the wheel energy.

    Parameters
    ----------
    car : FullCar
        The car the shape belongs to (its masses weight the energy).
    shape : ndarray
        (7,) or (14,) complex mode shape; only the 7 displacements ``q`` are used.

    Returns
    -------
    label : str
        ``heave``, ``pitch``, ``roll`` or ``wheel hop ...``.
    share : float
        The fraction (0..1] of the mode's kinetic energy in the named motion: near 1 a clean mode,
        lower a mixed one.

    Raises
    ------
    ParameterError
        ``car`` not a FullCar (``ParameterTypeError``), ``shape`` not of length 7 or 14, or all zero
        (a ``ValueError``).

    Examples
    --------
    >>> import numpy as np
    >>> car = FullCar()
    >>> mode_label(car, np.array([1e-3, 0, 0, 0, 0, 0, 0]))
    ('heave', 1.0)
    >>> mode_label(car, np.array([0, 0, 0, 1.0, -1.0, -1.0, 1.0]))
    ('wheel hop, warp', 1.0)
    """
    check_type("car", car, FullCar)
    q = np.asarray(shape)
    if q.ndim != 1 or q.shape[0] not in (7, 14) or q.dtype.kind not in "fiuc":
        raise ParameterError(f"shape of shape {q.shape}: must be a (7,) or (14,) mode shape of numbers")
    amp = np.sqrt(np.diag(car.M)) * q[:7]  # mass-weighted: |amp|^2 is the kinetic energy
    total = float(np.sum(np.abs(amp) ** 2))
    if not total > 0:
        raise ParameterError("shape: all zero; a mode shape has a non-zero displacement")
    energy = np.abs(amp) ** 2 / total
    body, wheels = energy[:3], energy[3:]
    if body.sum() >= wheels.sum():
        i = int(np.argmax(body))
        return BODY_DOF[i], float(body[i])
    w_amp, w_total = amp[3:], float(wheels.sum())
    i = int(np.argmax(wheels))
    if wheels[i] >= WHEEL_SHARE_FOR_AXLE * w_total:
        return f"wheel hop {CORNERS[i]}", float(wheels[i])
    for axle, idx in (("front", [0, 1]), ("rear", [2, 3])):
        if wheels[idx].sum() >= WHEEL_SHARE_FOR_AXLE * w_total:
            pair = w_amp[idx]
            shares = {"in phase": abs(pair[0] + pair[1]) ** 2 / 2, "left/right": abs(pair[0] - pair[1]) ** 2 / 2}
            name = max(shares, key=shares.__getitem__)
            return f"wheel hop {axle}, {name}", float(shares[name] / total)
    shares = {name: abs(np.dot(p, w_amp)) ** 2 / 4 for name, p in WHEEL_PATTERNS.items()}
    name = max(shares, key=shares.__getitem__)
    return f"wheel hop, {name}", float(shares[name] / total)


def modes(params: VehicleParams | None = None) -> list[dict[str, float | str]]:
    """The passive car's modes as python-control's ``damp`` reports them, one per pair, labelled.

    Parameters
    ----------
    params : VehicleParams, optional
        The car; default the paper's Table 2.

    Returns
    -------
    list of dict
        ``frequency_hz`` (undamped natural frequency, ``|p| / 2 pi``), ``damping_ratio``
        (``-Re p / |p|``), ``label`` (the dominant motion, :func:`mode_label`) and ``share`` (the
        fraction of the mode's kinetic energy in that motion), by frequency. A real pole (an
        overdamped motion) is a row of its own, as ``damp`` lists it.

    Raises
    ------
    SimulationError
        A mode that is not a finite number (parameters far outside the plausible range).

    Examples
    --------
    >>> rows = modes()
    >>> len(rows), rows[0]["frequency_hz"] < 2.0 < rows[-1]["frequency_hz"]
    (7, True)
    >>> [r["label"] for r in rows[:3]]
    ['heave', 'pitch', 'roll']
    """
    car = FullCar(params)
    A = car.minimal.A
    bad = "its state matrix is not finite" if not np.isfinite(A).all() else ""
    if not bad:
        poles, vectors = np.linalg.eig(A)
        out = []
        for p, v in zip(poles, vectors.T, strict=True):
            if p.imag < 0:  # one row per complex pair
                continue
            wn = abs(p)
            try:
                label, share = mode_label(car, v)
            except ParameterError:  # a shape of no motion: the eigenproblem failed (parameters out of range)
                label, share = "none", float("nan")
            out.append({"frequency_hz": float(wn / (2 * np.pi)),
                        "damping_ratio": float(-p.real / wn) if wn > 0 else float("nan"),
                        "label": label, "share": float(share)})
        bad = next((f"mode {i}: {k} = {r[k]}" for i, r in enumerate(out, 1) for k in ("frequency_hz", "damping_ratio",
                    "share") if not np.isfinite(r[k])), "")
    if bad:  # a result that is not a number is an error, never a row (nor invalid JSON)
        raise SimulationError(f"the car's modes are not numbers ({bad}); its parameters leave the range where"
                              " the linear model has modes (see PLAUSIBLE in suspension.model.params)")
    return sorted(out, key=lambda r: r["frequency_hz"])
