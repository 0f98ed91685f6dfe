"""The independent certificate of a design (:func:`certify`) and the H-infinity norm by Hamiltonian bisection."""

from __future__ import annotations

from typing import Any

import numpy as np

from suspension.design.cascade import cascade_check
from suspension.design.lmis import (
    NUMPY_BLOCKS,
    acceleration_corners,
    lmis_numpy,
    polytopic_lmis_numpy,
    region_lmi,
    scale,
)
from suspension.design.record import Design
from suspension.exceptions import ParameterError
from suspension.model.plant import Realization
from suspension.validation import check_array, check_count, check_number, check_type

__all__ = ["blend_statement", "certify", "hinf_norm", "failed_checks", "covered_fields", "certificate_mismatch",
           "CERTIFICATE_RTOL"]

#: A number of a stored certificate may differ from the recomputed one by this fraction (another
#: machine's BLAS and the H-infinity bisection's own tolerance, 1e-6, stay well within it).
CERTIFICATE_RTOL = 1e-5
#: Keys of a certificate that say where a worst case lies: ties between rules may fall either way
#: on another machine, so they are not compared.
_DESCRIPTIVE = ("where", "message")

# --------------------------------------------------------------------------------- certificate
def hinf_norm(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray | None = None,
              rtol: float = 1e-6) -> float:
    """H-infinity norm of a stable system from its Hamiltonian (Bruinsma-Steinbuch, bisection as a fallback).

    Independent of any LMI: a level ``g`` is exceeded iff the Hamiltonian of ``g`` has an
    imaginary-axis eigenvalue. The value returned is a level that is not exceeded, within ``rtol``
    of a gain ``|G(jw)|`` actually attained (so of the norm).

    Parameters
    ----------
    A, B, C : ndarray
    D : ndarray, optional
    rtol : float

    Returns
    -------
    float
        ``inf`` when ``A`` is not stable.

    Raises
    ------
    ParameterError
        A, B, C or D not real arrays of matching shapes (A square), or ``rtol`` not in (0, 1].

    Examples
    --------
    >>> import numpy as np
    >>> round(hinf_norm(np.array([[-2.0]]), np.array([[1.0]]), np.array([[1.0]])), 4)
    0.5
    """
    A = check_array("A", A, ndim=2)
    n = A.shape[0]
    if A.shape != (n, n) or n == 0:
        raise ParameterError(f"A of shape {A.shape}: must be square (n, n), n >= 1")
    B = check_array("B", B, shape=(n, None))
    C = check_array("C", C, shape=(None, n))
    D = np.zeros((C.shape[0], B.shape[1])) if D is None else check_array("D", D, shape=(C.shape[0], B.shape[1]))
    rtol = check_number("rtol", rtol, lo=0.0, hi=1.0, whole=True)
    if np.max(np.linalg.eigvals(A).real) >= 0:
        return np.inf
    eye = np.eye(n)

    def sigma_max(w: np.ndarray) -> float:  # the largest singular value over frequencies, one batched solve
        G = C @ np.linalg.solve(1j * np.asarray(w)[:, None, None] * eye - A, B) + D
        return float(np.linalg.svd(G, compute_uv=False)[:, 0].max())

    def crossings(g: float) -> np.ndarray:
        """The frequencies where some singular value of G(jw) equals ``g``: the Hamiltonian's
        imaginary-axis eigenvalues (none iff ``g`` exceeds the norm)."""
        R = g * g * np.eye(D.shape[1]) - D.T @ D
        Ri = np.linalg.inv(R)
        H = np.block([[A + B @ Ri @ D.T @ C, B @ Ri @ B.T],
                      [-C.T @ (np.eye(C.shape[0]) + D @ Ri @ D.T) @ C, -(A + B @ Ri @ D.T @ C).T]])
        ev = np.linalg.eigvals(H)
        return np.sort(ev.imag[np.abs(ev.real) < 1e-7 * max(1.0, np.abs(ev).max())])

    def exceeds(g: float) -> bool:
        return bool(crossings(g).size)

    # a lower bound from a coarse frequency grid, then the Bruinsma-Steinbuch iteration: at the level
    # just above the bound, the Hamiltonian's imaginary eigenvalues bracket the frequencies where G
    # exceeds it; the largest gain at their midpoints is the next (true) lower bound, converging
    # quadratically. The returned level is one whose Hamiltonian has no imaginary eigenvalue.
    lo = max(sigma_max(np.r_[0.0, np.logspace(-2, 4, 61)]), np.linalg.norm(D, 2))
    if lo > 0:
        for _ in range(30):
            g = lo * (1 + rtol)
            om = crossings(g)
            if not om.size:
                return g
            new = sigma_max(np.r_[0.5 * (om[:-1] + om[1:]), om]) if om.size > 1 else sigma_max(om)
            if not new > lo:  # no progress (a numerically doubtful crossing): bisect from here
                break
            lo = new
    hi = 2 * lo + 1e-12
    while exceeds(hi):
        lo, hi = hi, 2 * hi
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        if exceeds(mid):
            lo = mid
        else:
            hi = mid
    return hi


def certify(design: Design, n_blends: int = 200, seed: int = 0) -> dict[str, Any]:
    """Check a design in numpy, independently of the solver. Every check reports its figure.

    1. every LMI (26)-(28) of every rule and corner, rebuilt from the returned P and K, has its
       largest eigenvalue below ``-margin``; 2. P is positive definite; 3. every rule's closed loop
       is stable; 4. so are random convex blends of the gains; 5. each rule's H-infinity norm from
       the disturbance to each of its performance rows, computed by Hamiltonian bisection (no LMI),
       is within that rule's bound gamma_j / 2; 6. the gains are finite; 7. with a pole region
       (``spec.max_pole_radps``), every rule's region LMI, congruence-normalized by Q^-1/2, is below
       ``-margin``, and every rule's and blend's poles lie in the disk;
    8. with an inner loop (``spec.actuator``, ``spec.arc``), the cascade: the 14-state plant, every
       rule's and blend's gains and the linearized hydraulic inner loop
       (:func:`~suspension.design.cascade.cascade_check`) have every eigenvalue's real part at most
       half the outer loop's own (``CASCADE_MARGIN``), without the servo-valve lag
       (``cascade_stable``) and with the datasheet lag (``cascade_stable_valve_lag``).

    Parameters
    ----------
    design : Design
    n_blends : int
        Random convex blends of the gains checked for stability.
    seed : int

    Returns
    -------
    dict
        ``certified`` (bool), ``failed`` (names) and ``checks`` (each with ``figure`` and ``passed``);
        with an inner loop also ``cascade``: the outer loop's fastest pole, the inner loop's
        bandwidth and the cascade's worst real part with and without the lag (Hz, 1/s); and
        ``covers`` (:func:`covered_fields`): every field of the design the certificate was made
        for, the spec (``preset``, the membership among it) included, so a field changed after the
        certificate was made is found on load (:func:`certificate_mismatch`).

    Examples
    --------
    >>> from suspension.design import DesignCache, preset_spec
    >>> from suspension.model.params import VehicleParams
    >>> design = DesignCache.from_environment().get_or_solve(VehicleParams(), preset_spec("paper"))  # once: ~20 s
    >>> cert = certify(design)
    >>> cert["certified"], cert["failed"]
    (True, [])
    """
    check_type("design", design, Design, "a suspension.design.Design (synthesize, load_design)")
    n_blends = check_count("n_blends", n_blends, lo=0)
    seed = check_count("seed", seed, lo=0)
    spec = design.spec
    r = design.realization
    rules = np.array(spec.rules, dtype=float)
    sc = scale(r)
    S = sc.S
    Ps = [design.lyapunov] if spec.common_lyapunov else list(design.lyapunov)
    Qs = [np.linalg.inv(S @ p @ S) for p in Ps]  # scaled Q
    Ks = design.gains @ S / sc.su  # scaled gains
    gammas = design.rule_gammas if design.rule_gammas is not None else np.full(len(rules), design.gamma)
    Ys = np.array([Ks[j] @ (Qs[0] if len(Qs) == 1 else Qs[j]) for j in range(len(rules))])
    ts = gammas ** 2 / (4 * sc.t0)
    checks: dict[str, dict[str, Any]] = {}
    worst, where = -np.inf, ""
    polytopic = spec.comfort_synthesis == "h2"  # gains not made by the LMIs: the sector's vertices
    lmis = (polytopic_lmis_numpy(sc, spec, rules, Qs[0], Ys, ts, design.rho) if polytopic
            else lmis_numpy(sc, spec, rules, Qs, Ys, ts, design.rho))
    for label, L in lmis:
        e = float(np.linalg.eigvalsh(0.5 * (L + L.T)).max())
        if e > worst:
            worst, where = e, label
    checks["lmis_negative_definite"] = {"figure": worst, "limit": -spec.margin, "where": where,
                                        "count": len(lmis), "passed": bool(worst <= -spec.margin)}
    eigp = min(float(np.linalg.eigvalsh(p).min()) for p in Ps)
    checks["lyapunov_positive_definite"] = {"figure": eigp, "passed": bool(eigp > 0)}
    Acl = [r.A + r.B_u @ K for K in design.gains]
    amax = max(float(np.linalg.eigvals(a).real.max()) for a in Acl)
    checks["rules_stable"] = {"figure": amax, "passed": bool(amax < 0)}
    blends = np.zeros((0,) + design.gains.shape[1:])
    if len(rules) > 1:
        rng = np.random.default_rng(seed)
        w = rng.dirichlet(np.full(len(rules), 0.3), size=n_blends)
        blends = np.tensordot(w, design.gains, axes=1)  # (n_blends, 4, n): every blend in one batched call
        bmax = float(np.linalg.eigvals(r.A + r.B_u @ blends).real.max())
        checks["random_blends_stable"] = {"figure": bmax, "samples": n_blends, "passed": bool(bmax < 0)}
    every = np.concatenate([design.gains, blends])
    labels = [f"rule {j + 1}" for j in range(len(design.gains))] + [f"blend {b + 1}" for b in range(len(blends))]
    if spec.max_pole_radps is not None and spec.impose_pole_region:
        worst, where = -np.inf, ""
        for j in range(len(rules)):
            Q = Qs[0] if len(Qs) == 1 else Qs[j]
            L = region_lmi(NUMPY_BLOCKS, sc, sc.A @ Q, Q, Ys[j], spec.max_pole_radps)
            # congruence by diag(Q^-1/2, Q^-1/2), as (27)/(28): same inertia, margin free of Q's scale
            w, V = np.linalg.eigh(Q)
            T = np.kron(np.eye(2), V @ np.diag(w ** -0.5) @ V.T)
            e = float(np.linalg.eigvalsh(0.5 * (T @ L @ T + (T @ L @ T).T)).max())
            if e > worst:
                worst, where = e, f"rule {j + 1}"
        checks["region_lmis_negative_definite"] = {"figure": worst, "limit": -spec.margin, "where": where,
                                                   "count": len(rules), "passed": bool(worst <= -spec.margin)}
    if spec.max_pole_radps is not None:  # imposed or not, every rule's and blend's poles are in the disk
        ev = np.abs(np.linalg.eigvals(r.A + r.B_u @ every))
        j = int(np.argmax(ev.max(axis=1)))
        checks["poles_in_region"] = {"figure": float(ev.max()), "limit": spec.max_pole_radps,
                                     "where": f"{labels[j]}: |s| = {ev.max():.4g} rad/s",
                                     "passed": bool(ev.max() < spec.max_pole_radps)}
    worst_ratio, where = 0.0, ""
    wd = 0.0 if spec.common_lyapunov else spec.deflection_weight_per_s2
    for j, lam in enumerate([] if polytopic else rules):  # polytopic: no rule has rows; comfort_rule_within_own_bound
        acc = acceleration_corners(spec, lam)
        for i in range(4):
            if acc[i]:
                C = r.C_accel[i:i + 1] + r.D_accel[i:i + 1] @ design.gains[j]
            elif wd > 0:
                C = wd * r.C_deflection[i:i + 1]
            else:
                continue
            nrm = hinf_norm(Acl[j], r.B_w, C)
            ratio = nrm / (gammas[j] / 2)
            if ratio > worst_ratio:
                worst_ratio, where = ratio, f"rule {j + 1} corner {i + 1}: {nrm:.5g} vs {gammas[j] / 2:.5g}"
    if not polytopic:
        checks["hinf_within_bound"] = {"figure": worst_ratio, "where": where,
                                       "passed": bool(worst_ratio <= 1 + 1e-6)}
    if spec.rule_form in ("two-gain", "whole-car") and design.gamma_joint is not None:
        # the comfort rule's own bound (its own Lyapunov matrix, stage 1 and 2 of the single-rule
        # problem): what holds while every corner stays in its comfort region
        comfort = [j for j, lam in enumerate(rules) if np.all(lam == 1)]
        worst_c, where_c = 0.0, ""
        for j in comfort:
            # the H2 comfort rule's bound is on the four accelerations together, the LMI one's per corner
            outs = [slice(0, 4)] if polytopic else [slice(i, i + 1) for i in range(4)]
            for i, sl in enumerate(outs):
                C = r.C_accel[sl] + r.D_accel[sl] @ design.gains[j]
                ratio = hinf_norm(Acl[j], r.B_w, C) / (design.gamma_joint / 2)
                if ratio > worst_c:
                    worst_c, where_c = ratio, f"rule {j + 1} " + ("corners 1-4" if polytopic else f"corner {i + 1}")
        checks["comfort_rule_within_own_bound"] = {"figure": worst_c, "where": where_c,
                                                   "passed": bool(comfort and worst_c <= 1 + 1e-6)}
    if spec.comfort_synthesis == "h2":
        checks.update(h2_checks(design))
    checks["gains_finite"] = {"figure": float(np.abs(design.gains).max()),
                              "passed": bool(np.all(np.isfinite(design.gains)))}
    cascade = None
    if spec.actuator is not None and spec.arc is not None:
        n = 14  # the car's states come first in every realization (the road states are inputs here)
        plant = Realization("minimal", r.A[:n, :n], r.B_u[:n], r.B_w[:n], r.states[:n], r.disturbance,
                            r.C_accel[:, :n], r.D_accel, r.C_deflection[:, :n], r.C_tyre[:, :n], r.D_tyre_w)
        cascade = cascade_check(plant, every, spec.actuator, spec.arc, labels)
        for key, case in (("cascade_stable", "no_lag"), ("cascade_stable_valve_lag", "valve_lag"),
                          ("cascade_stable_simulated_lag", "simulated_valve_lag")):
            if case in cascade["cases"]:
                c = cascade["cases"][case]
                checks[key] = {"figure": c["max_real_per_s"], "limit": cascade["limit_per_s"], "lag_s": c["lag_s"],
                               "where": c["message"], "passed": c["passed"]}
    failed = [k for k, v in checks.items() if not v["passed"]]
    out: dict[str, Any] = {"certified": not failed, "failed": failed, "checks": checks}
    if cascade is not None:
        out["cascade"] = {"outer_fastest_pole_hz": cascade["outer_fastest_pole_hz"],
                          "outer_max_real_per_s": cascade["outer_max_real_per_s"],
                          "inner_bandwidth_hz": cascade["inner_bandwidth_hz"],
                          "inner_bandwidth_valve_lag_hz": cascade["cases"]["valve_lag"]["inner_bandwidth_hz"],
                          "max_real_per_s": cascade["cases"]["no_lag"]["max_real_per_s"],
                          "max_real_valve_lag_per_s": cascade["cases"]["valve_lag"]["max_real_per_s"],
                          "valve_lag_s": cascade["cases"]["valve_lag"]["lag_s"], "limit_per_s": cascade["limit_per_s"]}
    out["blend"] = blend_statement(design, out["certified"])
    if not spec.common_lyapunov:
        out["note"] = "per-rule Lyapunov matrices: a PDC blend of the gains is not covered by the LMIs"
    out["covers"] = covered_fields(design)
    return out


ISO_ROAD_POINTS = 4000


def iso_road_ratios(vehicle, gain: np.ndarray, speed_mps: float,
                    points: int = ISO_ROAD_POINTS) -> dict[str, np.ndarray]:
    """RMS dynamic tyre load and travel of ``u = K x`` relative to the passive car's, per corner, on an
    ISO 8608 road at ``speed_mps`` (both tracks independent, the rear wheels a wheelbase behind):
    the road's displacement PSD (n^-2 over 0.011-10 cycle/m) times each output's squared frequency
    response, summed over the tracks, integrated on a uniform grid. The responses are formed from the
    closed loop's eigen-decomposition, not by solving it at each frequency as the synthesis does
    (:mod:`suspension.design.h2`), so the two share no code.

    Parameters
    ----------
    vehicle : VehicleParams
    gain : ndarray (4, >= 14)
    speed_mps : float
    points : int

    Returns
    -------
    dict
        ``tyre`` and ``travel``, each (4,).
    """
    from suspension.model.plant import FullCar

    car = FullCar(vehicle)
    var = {label: _road_variances(car, K, speed_mps, points)
           for label, K in (("passive", np.zeros((4, 14))), ("active", np.asarray(gain)[:, :14]))}
    return {name: np.sqrt(var["active"][name] / var["passive"][name]) for name in ("tyre", "travel")}


def _road_variances(car, K: np.ndarray, speed_mps: float, points: int) -> dict[str, np.ndarray]:
    """The variances of :func:`iso_road_ratios` for one gain (``{"tyre", "travel"}``, each (4,))."""
    m = car.minimal
    vehicle = car.params
    static = car.static_tyre_load_n
    f = np.linspace(0.011 * speed_mps, min(10.0 * speed_mps, 150.0), points)
    w = 2 * np.pi * f
    psd = (f / speed_mps / 0.1) ** -2 / speed_mps
    delay = np.exp(-1j * w * (vehicle.a_m + vehicle.b_m) / speed_mps)
    lam, V = np.linalg.eig(m.A + m.B_u @ K)
    VB = np.linalg.solve(V, m.B_w)  # modal input map
    outs = {"tyre": (np.diag(car.k_t / static) @ m.C_tyre @ V, -np.diag(car.k_t / static)),
            "travel": (m.C_deflection @ V, np.zeros((4, 4)))}
    total = {name: np.zeros(4) for name in outs}
    for track in ((0, 2), (1, 3)):  # (front corner, rear corner) of the right, the left track
        v = np.zeros((len(w), 4), dtype=complex)
        v[:, track[0]] = 1.0
        v[:, track[1]] = delay
        # products by einsum, not matmul: matrices this thin (4000 columns) make a threaded BLAS spin
        # its threads, ten times the CPU on a shared machine
        modal = np.einsum("ij,fj->if", VB, v) / (1j * w[None, :] - lam[:, None])  # (n, F), shared by both outputs
        for name, (CV, Dy) in outs.items():
            h = np.einsum("ij,jf->if", CV, modal) + np.einsum("ij,fj->if", Dy, v)  # (4, F)
            total[name] += np.trapezoid(np.abs(h) ** 2 * psd[None, :], f, axis=1)
    return total


#: The ISO-road integral's accuracy against the synthesis' own (tests/test_h2.py), to which the H2
#: bounds are certified.
H2_CHECK_RTOL = 3e-3


def h2_checks(design: Design) -> dict[str, dict[str, Any]]:
    """The structured H2 synthesis' claims, checked without it: every rule's RMS dynamic tyre load and
    travel on the ISO roads of every design speed within the bounds its gain was made for (comfort or
    clearance), by :func:`iso_road_ratios`; and no gain on the road height.

    Parameters
    ----------
    design : Design

    Returns
    -------
    dict
        ``h2_bounds_met`` and ``no_road_feedback``, each with ``figure`` and ``passed``.
    """
    spec = design.spec
    speeds = design.synthesis.get("speeds_mps") or [10.0, 20.0, 30.0]
    rules = np.array(spec.rules, dtype=float)
    worst, where = 0.0, ""
    seen: dict[bytes, list[dict[str, np.ndarray]]] = {}
    from suspension.model.plant import FullCar

    car = FullCar(design.vehicle)
    passive: dict[float, dict[str, np.ndarray]] = {}  # the passive car's variances, once per speed

    def ratios(gain: np.ndarray, speed: float) -> dict[str, np.ndarray]:  # iso_road_ratios, passive shared
        if speed not in passive:
            passive[speed] = _road_variances(car, np.zeros((4, 14)), speed, ISO_ROAD_POINTS)
        active = _road_variances(car, np.asarray(gain)[:, :14], speed, ISO_ROAD_POINTS)
        return {name: np.sqrt(active[name] / passive[speed][name]) for name in ("tyre", "travel")}

    for j, lam in enumerate(rules):
        comfortable = bool(np.all(lam == 1)) or len(rules) == 1
        if not comfortable and spec.clearance_synthesis != "h2":
            continue  # a strut clearance gain has no H2 bounds
        bounds = ({"tyre": spec.tyre_load_ratio, "travel": spec.travel_ratio} if comfortable else
                  {"tyre": spec.clearance_tyre_load_ratio, "travel": spec.clearance_travel_ratio})
        # each gain at the speeds it was designed for (the clearance gain's may be its own)
        at = speeds if comfortable else (design.synthesis.get("clearance", {}).get("speeds_mps") or speeds)
        key = design.gains[j].tobytes() + repr(at).encode()
        if key not in seen:
            seen[key] = [ratios(design.gains[j], v) for v in at]
        for v, got in zip(at, seen[key], strict=True):
            for name, b in bounds.items():
                x = float(got[name].max() / b)
                if x > worst:
                    worst, where = x, (f"rule {j + 1} at {v:g} m/s: RMS {name} {got[name].max():.4g} x passive"
                                       f" against {b:g}")
    out = {"h2_bounds_met": {"figure": worst, "limit": 1 + H2_CHECK_RTOL, "where": where,
                             "passed": bool(worst <= 1 + H2_CHECK_RTOL)}}
    road = float(np.abs(design.gains[:, :, 14:]).max()) if design.gains.shape[2] > 14 else 0.0
    out["no_road_feedback"] = {"figure": road, "passed": bool(road == 0.0)}
    return out


def covered_fields(design: Design) -> dict[str, Any]:
    """The fields of a design that its certificate covers besides the matrices its checks test.

    The gains, Lyapunov matrix and realization are what the checks are computed from; these are
    the rest: the spec (``preset``: bounds, membership, rules, solver ...), the bounds and levels
    the checks hold the design to (``gamma``, ``rule_gammas``, ``gamma_joint``, ``rho``), the
    vehicle it was made for, and the solver's record (``status``, ``solver``, ``solve_time_s``,
    ``iterations``). Stored in the certificate, they make a design file whose fields were changed
    after it was certified detectable, naming the field.

    Parameters
    ----------
    design : Design

    Returns
    -------
    dict
        JSON-ready.

    Examples
    --------
    >>> from suspension.design import DesignCache, preset_spec
    >>> from suspension.model.params import VehicleParams
    >>> d = DesignCache.from_environment().get_or_solve(VehicleParams(), preset_spec("paper"))  # once: ~20 s
    >>> covers = covered_fields(d)
    >>> covers["preset"]["membership"], covers["status"]
    ({'low_m': 0.02, 'high_m': 0.06, 'shape': 'cosine'}, 'optimal')
    """
    return {"preset": design.spec.to_dict(), "gamma": float(design.gamma), "gamma_joint": design.gamma_joint,
            "rule_gammas": None if design.rule_gammas is None else [float(g) for g in design.rule_gammas],
            "rho": float(design.rho), "vehicle": design.vehicle.to_dict(), "status": design.status,
            "solver": design.solver, "solve_time_s": float(design.solve_time_s),
            "iterations": [dict(it) for it in design.iterations]}


def _same_number(a: Any, b: Any, rtol: float) -> bool:
    if a is None or b is None:  # a non-finite figure is stored as null
        return (a is None or not np.isfinite(a)) and (b is None or not np.isfinite(b))
    if not (np.isfinite(a) and np.isfinite(b)):
        return bool(a == b)
    return abs(a - b) <= rtol * max(abs(a), abs(b)) + 1e-300


def _is_num(x: Any) -> bool:
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, (bool, np.bool_))


def certificate_mismatch(stored: Any, fresh: Any, path: str = "", rtol: float = CERTIFICATE_RTOL,
                         exact: bool = False) -> tuple[str, Any, Any] | None:
    """The first place where a stored certificate differs from the recomputed one.

    Numbers agree within ``rtol`` (exactly, below ``covers``: a field is the file's own number);
    keys, booleans and texts must be equal, except the descriptive ``where``/``message``.

    Parameters
    ----------
    stored, fresh : dict
        The certificate as a file holds it, and :func:`certify`'s on that file's design.
    path : str
        Where ``stored`` sits (for the recursion).
    rtol : float
    exact : bool
        Compare numbers exactly.

    Returns
    -------
    (path, stored value, recomputed value) or None
        ``path`` like ``checks.hinf_within_bound.figure`` or ``covers.preset.membership.low_m``.

    Examples
    --------
    >>> certificate_mismatch({"checks": {"a": {"figure": 1.0}}}, {"checks": {"a": {"figure": 1.0 + 1e-9}}}) is None
    True
    >>> certificate_mismatch({"covers": {"preset": {"delta_m": 0.012}}}, {"covers": {"preset": {"delta_m": 0.02}}})
    ('covers.preset.delta_m', 0.012, 0.02)
    """
    exact = exact or path == "covers"
    if isinstance(fresh, dict):
        if not isinstance(stored, dict):
            return path, stored, fresh
        for k in sorted(set(stored) | set(fresh), key=str):
            where = f"{path}.{k}" if path else str(k)
            if k in _DESCRIPTIVE and not exact and not path.startswith("covers"):
                continue
            if k not in stored or k not in fresh:
                return where, stored.get(k, "(missing)"), fresh.get(k, "(missing)")
            hit = certificate_mismatch(stored[k], fresh[k], where, rtol, exact)
            if hit:
                return hit
        return None
    if isinstance(fresh, (list, tuple)):
        if not isinstance(stored, (list, tuple)) or len(stored) != len(fresh):
            return path, stored, list(fresh)
        for i, (a, b) in enumerate(zip(stored, fresh, strict=True)):
            hit = certificate_mismatch(a, b, f"{path}[{i}]", rtol, exact)
            if hit:
                return hit
        return None
    if _is_num(fresh) or (fresh is None and _is_num(stored)):
        if stored is not None and not _is_num(stored):
            return path, stored, fresh
        both = stored is not None and fresh is not None
        ok = (stored == fresh) if exact and both else _same_number(stored, fresh, rtol)
        return None if ok else (path, stored, fresh)
    if isinstance(fresh, (bool, np.bool_)):
        return None if (isinstance(stored, bool) and stored is bool(fresh)) else (path, stored, fresh)
    return None if stored == fresh else (path, stored, fresh)


def blend_statement(design: Design, certified: bool) -> dict[str, Any]:
    """What a design's certificate proves about the PDC blend of its rules, and what it does not.

    Parameters
    ----------
    design : Design
    certified : bool
        Whether every check passed.

    Returns
    -------
    dict
        ``covered`` (bool), ``proves`` and ``does_not_prove`` (text), and with one Lyapunov matrix
        ``road_energy_m2_per_s``: the largest ``integral |w|^2`` whose trajectories the rattle and
        force bounds are proven on.

    Examples
    --------
    >>> from suspension.design import DesignCache, preset_spec
    >>> from suspension.model.params import VehicleParams
    >>> d = DesignCache.from_environment().get_or_solve(VehicleParams(), preset_spec("clearance"))  # once: ~20 s
    >>> blend_statement(d, True)["covered"]
    True
    """
    spec = design.spec
    if design.n_rules == 1:
        return {"covered": bool(certified), "proves": "one rule: no blend", "does_not_prove": ""}
    if not spec.common_lyapunov:
        return {"covered": False, "proves": "each rule's own closed loop is stable with its own bound",
                "does_not_prove": "anything about a blend of the rules: each rule has its own Lyapunov"
                                  " matrix, so a state-dependent blend may be unstable"}
    energy = 4 * design.rho / design.gamma ** 2
    proves = (f"one Lyapunov matrix P for all {design.n_rules} rules: V = x'Px decreases along every PDC"
              " blend of the gains, for any membership values changing at any rate (so the state-dependent"
              " blend as it occurs), with the force saturated within the sector of eps ="
              f" {spec.epsilon:g}; V <= gamma^2/4 * integral |w|^2, so on every road with integral |w|^2 <="
              f" {energy:.4g} m^2/s the deflection stays within {spec.delta_m:g} m and the force within"
              f" {spec.sigma_n:g} N")
    if spec.comfort_synthesis == "h2":
        speeds = ", ".join(f"{v:g}" for v in design.synthesis.get("speeds_mps", []))
        proves += (f"; the comfort rule (rule 1, every corner below low_m = {spec.membership.low_m:g} m) has RMS"
                   " dynamic"
                   f" tyre load <= {spec.tyre_load_ratio:g} and RMS travel <= {spec.travel_ratio:g} times the passive"
                   f" car's at every corner on an ISO 8608 road at {speeds} m/s (linear), and (its own Lyapunov"
                   f" matrix) H-inf bound gamma/2 = {(design.gamma_joint or 0) / 2:.4g} from w to the four corner"
                   " accelerations")
    elif spec.rule_form == "two-gain":
        proves += (f"; the comfort rule alone has H-inf bound gamma/2 = {design.gamma_joint / 2:.4g} from w to each"
                   " corner's acceleration, which holds while every corner stays below the membership's"
                   f" low_m = {spec.membership.low_m:g} m (there the blend is that rule alone)")
    return {"covered": bool(certified), "proves": proves, "road_energy_m2_per_s": energy,
            "does_not_prove": "the bounds on roads of more energy (a severe bump), the acceleration bound"
                              " once a corner leaves its comfort region, or the hydraulic loop beyond its"
                              " linearization (the cascade checks)"}


def failed_checks(cert: dict[str, Any]) -> str:
    """The failed checks of a certificate, each with its figure and where: for an error message.

    Parameters
    ----------
    cert : dict
        What :func:`certify` returned.

    Returns
    -------
    str

    Examples
    --------
    >>> failed_checks({"failed": ["rules_stable"], "checks": {"rules_stable": {"figure": 0.5}}})
    'rules_stable (figure 0.5)'
    """
    parts = []
    for k in cert["failed"]:
        chk = cert["checks"][k]
        fig = chk.get("figure")
        parts.append(f"{k} (figure {fig:.4g}{', ' + chk['where'] if chk.get('where') else ''})"
                     if isinstance(fig, float) else k)
    return "; ".join(parts)
