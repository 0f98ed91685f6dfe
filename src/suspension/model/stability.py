"""RK4's step-size limit for a batch: the fastest mode of plant plus inner loop, before any run.

Classical RK4 on ``x' = lambda x`` multiplies the state by ``R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24``
per step, ``z = lambda dt``; the step is stable while ``|R(z)| <= 1``. The region reaches
``|z| = 2.785`` on the negative real axis and ``2.828`` on the imaginary axis, but only about
``2.62`` near 120 degrees (damping ratio 0.5), so the limit used here is the region's radius in
the direction of each eigenvalue (:func:`rk4_radius`), not one number. A step is refused above
``SAFETY * rk4_radius(angle) / |lambda|`` for the fastest mode.

Modes analysed (the linearization of every piece integrated inside the RK4 stages):

* the plant, minimal 14-state realization ``[q, q']``, ``M q'' + C q' + K q = ...``, with the
  suspension as built; with the bump stops engaged (spring ``k_s + k_bs``, damper
  ``c_s + c_bs``); and, with a hydraulic inner loop, with the bump stops engaged *and* the
  valve saturated: the actuator's hydraulic stiffness ``theta q1`` in parallel with the spring
  (the message's "suspension" stiffness is the sum in that case). That stiffness is what
  the piston presents when the valve saturates: ``F_a' = -theta q1 (y_s' - y_u') + ...`` with the
  spool term fixed, i.e. ``F_a = -theta q1 d + const`` (below saturation ARC's ``+q1 v`` term
  cancels it exactly). Tyre lift-off only removes stiffness, so it is not a separate case.
* the inner loop's own rates (:meth:`suspension.actuators.hydraulic.HydraulicInnerLoop.rk4_modes`): the
  command filter's Butterworth pair ``2 pi f_c e^{+-i 135 deg}``; the force-error loop
  ``Z' = -k Z`` with ``k = c1 theta / theta_min + cap theta / theta_M`` for ARC (``theta_hat`` at
  its lower bound, the robust gain at its cap) and ``k = c1 theta / theta_nominal`` for
  backstepping; with a valve lag ``tau`` the pair ``s^2 + s / tau + k / tau = 0``.

The outer controller is not in this analysis: it is sampled and held over each step (zero-order
hold), outside the RK4 stages, so a gain too high for the step is a sampled-data instability;
the engines' divergence detection stops such a run. The adaptation of ``theta_hat`` is slow
(rates of order ``eta``) and is left out.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from suspension.exceptions import ParameterError

__all__ = ["Mode", "RK4_REAL_LIMIT", "RK4_IMAG_LIMIT", "SAFETY", "rk4_radius", "plant_mode",
           "fastest_mode", "max_stable_dt", "check_step"]

RK4_REAL_LIMIT = 2.785  # |lambda dt| where RK4's region meets the negative real axis
RK4_IMAG_LIMIT = 2.828  # ... and the imaginary axis (2 sqrt 2)
SAFETY = 0.9  # fraction of the stability limit a step may use: margin for the nonlinearities


@dataclass(frozen=True)
class Mode:
    """An eigenvalue ``eig`` (1/s) of the linearized loop, a name and what sets it.

    Attributes
    ----------
    name : str
        What oscillates or decays, e.g. ``"wheel-hop mode with the bump stops engaged"``.
    eig : complex
        The eigenvalue (rad/s), in the closed left half-plane for a stable loop.
    detail : str
        The parameters that set it, for a refusal's message (may be empty).

    Examples
    --------
    >>> m = Mode("force loop", -1000.0)
    >>> m.rate_per_s, round(m.radius, 3), round(m.max_dt_s, 6)  # 0.9 x 2.785 / 1000 s
    (1000.0, 2.785, 0.002507)
    """

    name: str
    eig: complex
    detail: str = ""

    @property
    def rate_per_s(self) -> float:
        """``|lambda|``, rad/s."""
        return float(abs(self.eig))

    @property
    def radius(self) -> float:
        """RK4's ``|lambda dt|`` limit in this mode's direction (:func:`rk4_radius`, tabulated)."""
        return float(_radius_of(np.array([self.eig]))[0])

    @property
    def max_dt_s(self) -> float:
        """The largest RK4 step that keeps this mode stable, with :data:`SAFETY` applied."""
        return SAFETY * self.radius / self.rate_per_s if self.rate_per_s > 0 else np.inf


def _rk4_gain(z: np.ndarray) -> np.ndarray:
    return np.abs(1 + z + z ** 2 / 2 + z ** 3 / 6 + z ** 4 / 24)


def rk4_radius(eig: complex) -> float:
    """The radius of RK4's stability region in the direction of ``eig``: the smallest ``r`` with
    ``|R(r e^{i arg eig})| > 1`` (2.785 on the real axis, 2.828 on the imaginary axis). An
    eigenvalue in the right half-plane is unstable in any case and gets the real-axis figure.

    Parameters
    ----------
    eig : complex
        The eigenvalue; only its direction ``arg eig`` matters.

    Returns
    -------
    float
        The limit on ``|eig| dt`` (dimensionless), bisected to ~1e-12.

    Examples
    --------
    The two axis limits of the classical RK4 region, and the narrower one at 120 degrees
    (damping ratio 0.5):

    >>> import numpy as np
    >>> [round(rk4_radius(z), 3) for z in (-1.0, 1j, np.exp(2j * np.pi / 3))]
    [2.785, 2.828, 2.623]
    """
    phi = np.angle(complex(eig))
    if np.cos(phi) > 1e-12:
        return RK4_REAL_LIMIT
    d = np.exp(1j * phi)
    r = np.linspace(1e-3, 3.2, 3201)  # the region lies inside |z| < 3.2 in the left half-plane
    out = np.flatnonzero(_rk4_gain(r * d) > 1.0 + 1e-12)
    hi = r[out[0]] if out.size else 3.2
    lo = hi - (r[1] - r[0])
    for _ in range(40):  # bisect the boundary to ~1e-12
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _rk4_gain(np.array(mid * d)) <= 1.0 + 1e-12 else (lo, mid)
    return float(lo)


def _plant_matrices(T, inertia, m_u, k, c, k_t) -> np.ndarray:
    """Batched minimal-realization ``A`` (B,14,14) from corner maps (B,4,3) and (B,4) arrays."""
    b = T.shape[0]
    D = np.concatenate([T, -np.broadcast_to(np.eye(4), (b, 4, 4))], axis=2)  # (B,4,7)
    K = np.einsum("bci,bc,bcj->bij", D, k, D)
    K[:, 3:, 3:] += k_t[:, :, None] * np.eye(4)
    C = np.einsum("bci,bc,bcj->bij", D, c, D)
    minv = 1.0 / np.concatenate([inertia, m_u], axis=1)  # (B,7)
    A = np.zeros((b, 14, 14))
    A[:, :7, 7:] = np.eye(7)
    A[:, 7:, :7] = -minv[:, :, None] * K
    A[:, 7:, 7:] = -minv[:, :, None] * C
    return A


def _variants(car, idx: np.ndarray, hydraulic_npm: float):
    """(label, k, c) per plant case for the scenarios ``idx`` of ``car`` (an engine CarBatch)."""
    ks, cs = car.k_s[idx], car.c_s[idx]
    kbs, cbs = car.k_bs[idx], car.c_bs[idx]  # (B,1); zero where bump stops are off
    out = [("", ks, cs)]
    if np.any(kbs > 0) or np.any(cbs > 0):
        out.append((" with the bump stops engaged", ks + kbs, cs + cbs))
    if hydraulic_npm > 0:
        out.append((" with the bump stops engaged and the valve saturated", ks + kbs + hydraulic_npm, cs + cbs))
    return out


def _name_plant_mode(car, i: int, A: np.ndarray, eig: complex, k: np.ndarray) -> tuple[str, str]:
    """'wheel-hop' or 'body heave/pitch/roll' from the eigenvector, and what sets its rate."""
    w, v = np.linalg.eig(A)
    vec = v[:, int(np.argmin(np.abs(w - eig)))][:7]
    corner_body = np.abs(car.T[i] @ vec[:3])
    wheel = np.abs(vec[3:7])
    if wheel.max() >= corner_body.max():
        c = int(np.argmax(wheel))
        return "wheel-hop", (f"tyre {car.k_t[i, c]:.3g} N/m, suspension {k[c]:.3g} N/m,"
                             f" unsprung mass {1.0 / car.inv_mu[i, c]:.3g} kg")
    dof = int(np.argmax(np.abs(vec[:3]) * np.array([1.0, *np.abs(car.T[i, :, 1:]).max(axis=0)])))
    what = ("heave", "pitch", "roll")[dof]
    inertia = 1.0 / car.inv_body[i, dof]
    unit = "kg" if dof == 0 else "kg m^2"
    return f"body {what}", f"suspension {k.max():.3g} N/m, {what} inertia {inertia:.4g} {unit}"


@functools.cache
def _radius_table() -> tuple[np.ndarray, np.ndarray]:
    """:func:`rk4_radius` on angles 90..180 deg in 0.5 deg steps (computed once, read-only): the
    same arithmetic on all 361 directions at once (a loop over them was a third of a second of every
    run's start; tests/test_divergence.py holds the two equal to the bit)."""
    phi = np.linspace(np.pi / 2, np.pi, 361)
    d = np.exp(1j * np.angle(np.exp(1j * phi)))[:, None]  # as rk4_radius takes each direction
    r = np.linspace(1e-3, 3.2, 3201)
    past = _rk4_gain(r[None, :] * d) > 1.0 + 1e-12
    hi = np.where(past.any(axis=1), r[np.argmax(past, axis=1)], 3.2)
    lo = hi - (r[1] - r[0])
    d = d[:, 0]
    for _ in range(40):  # bisect every boundary to ~1e-12
        mid = 0.5 * (lo + hi)
        inside = _rk4_gain(mid * d) <= 1.0 + 1e-12
        lo, hi = np.where(inside, mid, lo), np.where(inside, hi, mid)
    return phi, lo


def _radius_of(eigs: np.ndarray) -> np.ndarray:
    """RK4's radius in the direction of each eigenvalue, vectorized: the smaller of the two
    neighbouring entries of a 0.5-degree table of :func:`rk4_radius` (conservative)."""
    phi_t, r_t = _radius_table()
    phi = np.clip(np.abs(np.angle(eigs)), phi_t[0], phi_t[-1])  # passive: closed left half-plane
    j = np.clip(np.searchsorted(phi_t, phi), 1, phi_t.size - 1)
    return np.minimum(r_t[j - 1], r_t[j])


def _rate_bound(car, idx: np.ndarray, k: np.ndarray, c: np.ndarray) -> np.ndarray:
    """An upper bound on ``|lambda|`` of each plant in ``idx``, cheap (no eigenvalues).

    For an eigenpair of ``lambda^2 M + lambda C + K`` with ``m, c, k`` the Rayleigh quotients of
    ``v``, complex roots have ``|lambda|^2 = k/m`` and real ones ``|lambda| <= c/m``; so
    ``|lambda| <= max(sqrt(lmax(M^-1 K)), lmax(M^-1 C))``, each bounded by Gershgorin's row sums
    of ``M^-1/2 K M^-1/2``. Stiffer springs and dampers only raise it (Loewner order).
    """
    A = _plant_matrices(car.T[idx], 1.0 / car.inv_body[idx], 1.0 / car.inv_mu[idx], k, c, car.k_t[idx])
    sq = np.sqrt(np.concatenate([1.0 / car.inv_body[idx], 1.0 / car.inv_mu[idx]], axis=1))  # sqrt(diag M)
    scale = sq[:, :, None] / sq[:, None, :]  # M^1/2 (M^-1 K) M^-1/2 = M^-1/2 K M^-1/2
    kk = np.abs(A[:, 7:, :7] * scale).sum(axis=2).max(axis=1)
    cc = np.abs(A[:, 7:, 7:] * scale).sum(axis=2).max(axis=1)
    return np.maximum(np.sqrt(kk), cc)


def plant_mode(car, hydraulic_stiffness_npm: float = 0.0, dt_s: float | None = None) -> tuple[Mode | None, int]:
    """The plant mode that limits the step most over the batch ``car`` (an engine
    :class:`~suspension.simulation.engine.CarBatch`) and the cases of the module docstring, and the index of
    the first scenario it belongs to. Vectorized over the batch's distinct vehicles.

    With ``dt_s``, vehicles that a cheap bound on ``|lambda|`` (Gershgorin) clears for that step
    are not analysed, and ``(None, -1)`` means every vehicle is cleared.

    Parameters
    ----------
    car : CarBatch
        The batch's vehicles (:class:`suspension.model.batch.CarBatch`).
    hydraulic_stiffness_npm : float
        The saturated valve's stiffness ``theta q1`` (N/m) in parallel with each spring; 0 for
        an inner loop without one.
    dt_s : float, optional
        The step (s) to clear vehicles for; ``None``: analyse every distinct vehicle.

    Returns
    -------
    mode : Mode or None
        The limiting plant mode.
    index : int
        The first scenario with that vehicle, or -1 with ``mode`` ``None``.

    Examples
    --------
    The default car's wheel hop on the bump stops, near ``sqrt((k_t + k_s + k_bs) / m_u)`` =
    78 rad/s (plus the damping):

    >>> from suspension import VehicleParams
    >>> from suspension.model.batch import CarBatch
    >>> m, i = plant_mode(CarBatch(VehicleParams()))
    >>> m.name, round(m.rate_per_s, 1), i
    ('wheel-hop mode with the bump stops engaged', 80.0, 0)
    """
    first: dict = {}
    for i, p in enumerate(car.params):
        first.setdefault(p, i)
    idx = np.fromiter(first.values(), dtype=int, count=len(first))
    cases = _variants(car, idx, hydraulic_stiffness_npm)
    if dt_s is not None:
        _, k, c = cases[-1]  # the stiffest case bounds the others
        bound = _rate_bound(car, idx, np.broadcast_to(k, (idx.size, 4)), np.broadcast_to(c, (idx.size, 4)))
        keep = dt_s * bound > SAFETY * _radius_table()[1].min()
        if not keep.any():
            return None, -1
        idx = idx[keep]
        cases = _variants(car, idx, hydraulic_stiffness_npm)
    T, inertia, mu, kt = car.T[idx], 1.0 / car.inv_body[idx], 1.0 / car.inv_mu[idx], car.k_t[idx]
    rows = np.arange(idx.size)
    best_dt = np.full(idx.size, np.inf)
    best_eig = np.zeros(idx.size, dtype=complex)
    best_case = np.zeros(idx.size, dtype=int)
    mats = []
    for v, (_, k, c) in enumerate(cases):
        A = _plant_matrices(T, inertia, mu, np.broadcast_to(k, (idx.size, 4)),
                            np.broadcast_to(c, (idx.size, 4)), kt)
        mats.append(A)
        eigs = np.linalg.eigvals(A)  # (B,14)
        mag = np.abs(eigs)
        dts = np.where(mag > 0, SAFETY * _radius_of(eigs) / np.where(mag > 0, mag, 1.0), np.inf)
        m = np.argmin(dts, axis=1)
        better = dts[rows, m] < best_dt
        best_dt = np.where(better, dts[rows, m], best_dt)
        best_eig = np.where(better, eigs[rows, m], best_eig)
        best_case = np.where(better, v, best_case)
    j = int(np.argmin(best_dt))
    label, k, _ = cases[best_case[j]]
    k_j = np.broadcast_to(k, (idx.size, 4))[j]
    name, detail = _name_plant_mode(car, int(idx[j]), mats[best_case[j]][j], complex(best_eig[j]), k_j)
    return Mode(name + " mode" + label, complex(best_eig[j]), detail), int(idx[j])


def fastest_mode(car, inner=None, dt_s: float | None = None) -> tuple[Mode | None, int | None]:
    """The mode that sets the smallest stable RK4 step for the batch ``car`` with ``inner``, and
    the scenario it belongs to (``None``: the inner loop's, the same in every scenario). Any
    inner loop may offer ``rk4_modes()`` (a list of :class:`Mode`) and
    ``hydraulic_stiffness_npm``; :class:`~suspension.actuators.hydraulic.HydraulicInnerLoop` does.
    With ``dt_s``, plant modes cleared for that step by a cheap bound are skipped (the result is
    then ``(None, -1)`` when nothing limits ``dt_s``).

    Parameters
    ----------
    car : CarBatch
        The batch's vehicles (:class:`suspension.model.batch.CarBatch`).
    inner : object, optional
        The inner loop; ``None`` (or one without ``rk4_modes``): the plant alone.
    dt_s : float, optional
        The step (s) to clear plant modes for.

    Returns
    -------
    mode : Mode or None
        The mode with the smallest :attr:`Mode.max_dt_s`.
    where : int or None
        Its scenario (plant mode), ``None`` (the inner loop's), or -1 (nothing limits ``dt_s``).

    Examples
    --------
    Under ARC the force loop is the fastest: ``k = c1 theta/theta_min + cap theta/theta_M`` =
    100 x 1.684 + 1000 x 0.718 = 886 1/s:

    >>> from suspension import VehicleParams
    >>> from suspension.actuators.hydraulic import HydraulicInnerLoop
    >>> from suspension.model.batch import CarBatch
    >>> m, where = fastest_mode(CarBatch(VehicleParams()), HydraulicInnerLoop())
    >>> m.name, round(m.rate_per_s, 1), where
    ('arc force loop', 886.2, None)
    """
    mode, where = plant_mode(car, float(getattr(inner, "hydraulic_stiffness_npm", 0.0)), dt_s)
    best: tuple[Mode | None, int | None] = (mode, where)
    rk4_modes = getattr(inner, "rk4_modes", None)
    for m in (rk4_modes() if rk4_modes is not None else ()):
        if best[0] is None or m.max_dt_s < best[0].max_dt_s:
            best = (m, None)
    return best


def max_stable_dt(car, inner=None) -> tuple[float, Mode]:
    """The largest RK4 step (s) :func:`check_step` accepts for the batch ``car`` with ``inner``,
    and the mode that sets it.

    Parameters
    ----------
    car : CarBatch
        The batch's vehicles (:class:`suspension.model.batch.CarBatch`).
    inner : object, optional
        The inner loop; ``None``: the plant alone.

    Returns
    -------
    dt_s : float
        ``SAFETY * rk4_radius / |lambda|`` of the fastest mode (s).
    mode : Mode
        That mode.

    Examples
    --------
    >>> from suspension import VehicleParams
    >>> from suspension.actuators.hydraulic import HydraulicInnerLoop
    >>> from suspension.model.batch import CarBatch
    >>> dt, m = max_stable_dt(CarBatch(VehicleParams()), HydraulicInnerLoop())
    >>> round(dt, 6), m.name  # 0.9 x 2.785 / 886.2 s
    (0.002829, 'arc force loop')
    """
    m, _ = fastest_mode(car, inner)
    assert m is not None
    return m.max_dt_s, m


def _round_down(x: float) -> float:
    """``x`` rounded down to two significant digits, so the figure printed is itself accepted."""
    e = np.floor(np.log10(x)) - 1
    return float(np.floor(x / 10 ** e) * 10 ** e)


def check_step(dt_s: float, car, inner=None) -> None:
    """Refuse (:class:`ParameterError`) a step ``dt_s`` above RK4's limit for the fastest mode,
    naming the mode and the largest stable step.

    Parameters
    ----------
    dt_s : float
        The RK4 step (s), already checked finite and > 0.
    car : CarBatch
        The batch's vehicles (:class:`suspension.model.batch.CarBatch`).
    inner : object, optional
        The inner loop; ``None``: the plant alone.

    Raises
    ------
    ParameterError
        ``dt_s > max_stable_dt(car, inner)``; the message names the mode, its rate, what sets it,
        the scenario (in a batch of several) and the largest step, rounded down.

    Examples
    --------
    >>> from suspension import VehicleParams
    >>> from suspension.actuators.hydraulic import HydraulicInnerLoop
    >>> from suspension.model.batch import CarBatch
    >>> check_step(1e-3, CarBatch(VehicleParams()), HydraulicInnerLoop())  # accepted: nothing happens
    >>> check_step(5e-3, CarBatch(VehicleParams()), HydraulicInnerLoop())  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: dt = 0.005 s is above RK4's stability limit for the arc force loop ...
    """
    m, where = fastest_mode(car, inner, dt_s)
    if m is None or dt_s <= m.max_dt_s:
        return
    detail = f" ({m.detail})" if m.detail else ""
    who = f"scenario {where}: " if where is not None and car.n > 1 else ""
    largest = f"{_round_down(m.max_dt_s):.1e}".replace("e-0", "e-")
    raise ParameterError(
        f"{who}dt = {dt_s!r} s is above RK4's stability limit for the {m.name} at {m.rate_per_s:.4g} rad/s"
        f"{detail}: use dt <= {largest} s (|lambda| dt <= {m.radius:.3f} in this mode's"
        f" direction, times a safety factor {SAFETY:g})")
