"""T-S fuzzy constrained H-infinity state feedback from LMIs (26)-(28) of the paper.

For rule ``j`` and corner ``i`` (``lambda = RULES[j, i]``), with ``Q = P^-1``, ``Y_j = K_j Q``,
``c = (1+eps)/2``, ``t = gamma^2/4``:

(26) ``[[A Q + Q A' + c (Y' B' + B Y) + B B'/kappa, Y', Q psi', E],
        [Y, -(2/(1-eps))^2/kappa I, 0, 0], [psi Q, 0, -1, 0], [E', 0, 0, -t I]] < 0``
     with ``psi Q = lambda (C_acc,i Q + D_acc,i Y)``: the H-infinity bound on corner-i sprung
     acceleration under actuator saturation (sector ``eps``, Lemmas 1-2);
(27) ``[[-1, sqrt(rho) phi Q], [., -delta^2 Q]] < 0`` with ``phi = (1 - lambda) C_defl,i``: the
     rattle-space bound ``|y_s - y_u| <= delta`` on the invariant ellipsoid ``x' P x <= rho``;
(28) ``[[-1, sqrt(rho) Y_i], [., -sigma^2 Q]] < 0``: the force bound ``|u_i| <= sigma``.

12 LMIs a rule, 192 in all, minimizing ``gamma^2``. With one common ``Q`` (the default) every LMI is
affine in ``Y_j``, so every PDC blend of the gains satisfies it: the blend is certified. With
``common_lyapunov=False`` each rule has its own ``Q_j`` (as the paper writes), and the blend is
*not* covered by the certificate.

The LMIs are posed on the 18-state design realization (:meth:`FullCar.design`): the plant plus a
stable road-shaping filter, so the disturbance ``w`` is a filtered road velocity, as the paper's
``gamma`` requires (NOTES.md). The paper's 16-state corner form is not stabilizable and is refused.

Numerics: states are balanced by the disturbance Gramian of the passive car, forces are in kN,
every LMI is imposed with ``<= -2 margin I`` and the certificate checks ``<= -margin I``, so the
strictness survives the solver's tolerance.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
import scipy.linalg as sla

from suspension.exceptions import DesignError, DesignFileError, NotCertifiedError, ParameterError
from suspension.model.fuzzy import RULES, Membership
from suspension.model.params import CORNERS, VehicleParams
from suspension.model.plant import FullCar, Realization, pbh_uncontrollable_modes

__all__ = ["HinfSpec", "PRESETS", "DesignError", "DesignFileError", "NotCertifiedError", "Design",
           "synthesize", "certify", "hinf_norm", "diagnose", "preset_spec", "check_rules", "save_design",
           "load_design", "check_design_vehicle", "cached_design", "cache_dir", "DESIGN_FORMAT", "MATCH_RTOL",
           "SIMULATION_ONLY_FIELDS"]

FORCE_SCALE_N = 1000.0  # the solver sees forces in kN
DISTURBANCE_SCALE = 100.0  # gamma^2/4 is of this order: the solver sees it near 1
RATTLE_SLACK = 1e-3  # (27) is imposed as |deflection| <= sqrt(1 - 1e-3) delta
SOLVER_TOL = 1e-6  # Clarabel's gap and feasibility tolerances; the margin stays well above


def _short(value: Any, limit: int = 60) -> str:
    """``repr`` of a value a user wrote, cut to ``limit`` characters (a matrix would fill a screen)."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 4] + " ..."


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def check_rules(rules: Any, key: str) -> None:
    """Refuse a rule table that PDC cannot blend: rows of four premises, each 0 or 1, and either one
    rule or all 16 combinations once each (only then do the weights sum to 1 at every state).

    Raises
    ------
    ParameterError
        Naming ``key`` (and the entry), the value and what is allowed.
    """
    if not isinstance(rules, (list, tuple)) or not rules:
        raise ParameterError(f"{key} = {_short(rules)}: must be a non-empty list of rules, each a list"
                             " of 4 premises (FR, FL, RR, RL), 0 or 1")
    for j, row in enumerate(rules):
        if not isinstance(row, (list, tuple)) or len(row) != 4:
            raise ParameterError(f"{key}[{j}] = {_short(row)}: must be a list of 4 premises (FR, FL, RR,"
                                 " RL), each 0 or 1")
        for i, v in enumerate(row):
            if not _is_number(v) or v not in (0, 1):
                raise ParameterError(f"{key}[{j}][{i}] = {_short(v)}: must be 0 (weight the deflection)"
                                     " or 1 (weight the acceleration)")
    rows = [tuple(int(v) for v in r) for r in rules]
    if len(rows) != 1 and sorted(rows) != sorted(tuple(int(v) for v in r) for r in RULES):
        raise ParameterError(f"{key}: {len(rows)} rules{' with repeats' if len(set(rows)) < len(rows) else ''};"
                             " must be one rule, or the 16 premise combinations of Table 1 once each"
                             " (otherwise the PDC weights do not sum to 1)")


def _check_spec_values(v: dict[str, Any], section: str) -> None:
    """Types and ranges of every :class:`HinfSpec` field, named ``<section>.<field>``."""
    if not isinstance(v["name"], str) or not v["name"]:
        raise ParameterError(f"{section}.name = {_short(v['name'])}: must be a non-empty string")
    for k in ("epsilon", "kappa", "delta_m", "sigma_n", "road_filter_rad_s", "margin",
              "deflection_weight_per_s2"):
        x = v[k]
        if not (_is_number(x) and np.isfinite(x) and x > 0):
            raise ParameterError(f"{section}.{k} = {_short(x)}: must be a finite number > 0")
    if not v["epsilon"] < 1:
        raise ParameterError(f"{section}.epsilon = {v['epsilon']!r}: must be in (0, 1)")
    for k in ("rho", "road_energy"):
        x = v[k]
        if x is not None and not (_is_number(x) and np.isfinite(x) and x > 0):
            raise ParameterError(f"{section}.{k} = {_short(x)}: must be null or a finite number > 0")
    if v["rho"] is None and v["road_energy"] is None:
        raise ParameterError(f"{section}.road_energy = None: must be > 0 when rho is taken from the road")
    for k in ("common_lyapunov", "fallback"):
        if not isinstance(v[k], bool):
            raise ParameterError(f"{section}.{k} = {_short(v[k])}: must be true or false")
    if not isinstance(v["membership"], Membership):
        raise ParameterError(f"{section}.membership = {_short(v['membership'])}: must be a Membership")
    check_rules(v["rules"], f"{section}.rules")
    if v["solver"] not in ("CLARABEL", "SCS"):
        raise ParameterError(f"{section}.solver = {_short(v['solver'])}: must be CLARABEL or SCS")


@dataclass(frozen=True)
class HinfSpec:
    """Numbers of one synthesis. See :data:`PRESETS` for what each preset means.

    ``rho`` is the invariant-ellipsoid level; ``None`` means: take it from the design road,
    ``rho = gamma^2/4 * road_energy`` (``road_energy`` = the bound on the integral of |w|^2, m^2/s),
    found by fixed-point iteration on gamma^2 so that eq. (38)-(41) really guarantee the
    deflection and force bounds on any road of that energy.
    """

    name: str = "paper"
    epsilon: float = 0.96
    kappa: float = 0.00016
    rho: float | None = 1e-4
    delta_m: float = 0.012
    sigma_n: float = 10000.0
    road_energy: float | None = None
    road_filter_rad_s: float = 2 * np.pi * 0.011 * 10.0
    common_lyapunov: bool = True
    margin: float = 1e-5
    deflection_weight_per_s2: float = 100.0
    membership: Membership = field(default_factory=Membership)
    rules: tuple[tuple[int, ...], ...] = tuple(tuple(int(v) for v in r) for r in RULES)
    solver: str = "CLARABEL"
    fallback: bool = False  # retry with SCS when Clarabel fails (off by default: slow, rarely accurate)

    def __post_init__(self) -> None:
        _check_spec_values({f.name: getattr(self, f.name) for f in fields(self)}, "design")

    @classmethod
    def from_dict(cls, data: Any, section: str = "preset") -> HinfSpec:
        """The spec of a :meth:`to_dict` record, every key required and checked.

        Raises
        ------
        ParameterError
            Naming ``<section>.<key>``, the value and what is allowed, for a record that is not an
            object, an unknown or missing key, or a value of the wrong type or range.
        """
        if not isinstance(data, dict):
            raise ParameterError(f"{section} = {_short(data)}: must be an object with the keys"
                                 f" {', '.join(f.name for f in fields(cls))}")
        names = [f.name for f in fields(cls)]
        unknown = sorted(set(data) - set(names))
        if unknown:
            raise ParameterError(f"{section}.{unknown[0]}: unknown key; allowed: {', '.join(names)}")
        missing = [k for k in names if k not in data]
        if missing:
            raise ParameterError(f"{section}.{missing[0]}: missing")
        values = dict(data)
        mem = values["membership"]
        if not isinstance(mem, dict):
            raise ParameterError(f"{section}.membership = {_short(mem)}: must be an object with the"
                                 " keys low_m, high_m, shape")
        mnames = [f.name for f in fields(Membership)]
        bad = sorted(set(mem) - set(mnames))
        if bad:
            raise ParameterError(f"{section}.membership.{bad[0]}: unknown key; allowed: {', '.join(mnames)}")
        try:
            values["membership"] = Membership(**mem)
        except ParameterError as exc:  # Membership names its fields "membership.<key>"
            raise ParameterError(f"{section}.{exc}") from None
        rules = values["rules"]
        if isinstance(rules, list) and all(isinstance(r, list) for r in rules):
            values["rules"] = tuple(tuple(r) for r in rules)
        _check_spec_values(values, section)
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["rules"] = [list(r) for r in self.rules]
        return d


def _road_energy(road_name: str) -> float:
    """Integral of |w|^2 over the four corners for a preset road, w = y0' + alpha y0."""
    from suspension.model.road import preset

    r = preset(road_name)
    t = np.arange(0, 6.0, 1e-4)
    d, v = r.corner_inputs(t, 2.6)
    alpha = 2 * np.pi * 0.011 * r.speed_mps
    return float(np.trapezoid(np.sum((v + alpha * d) ** 2, axis=1), t))


def preset_spec(name: str, vehicle: VehicleParams | None = None, force_limit_n: float = 13350.0) -> HinfSpec:
    """``paper``: Table 3 as printed, road velocity (filtered) as the disturbance.

    ``physical``: rattle bound ``delta`` = the vehicle's rattle limit (m); force bound
    ``sigma = F_max/eps`` with ``F_max`` the actuator force limit (N), so the sector of Lemma 1
    covers the saturation at ``F_max``; ``rho`` from the energy of the ``mild`` road (m^2/s), so the
    bounds are guaranteed on that road.
    """
    vehicle = vehicle or VehicleParams()
    if name == "paper":
        return HinfSpec()
    if name == "physical":
        eps = 0.96
        lim = vehicle.rattle_limit_m
        return HinfSpec(name="physical", epsilon=eps, rho=None, delta_m=lim,
                        sigma_n=force_limit_n / eps, road_energy=_road_energy("mild"),
                        membership=Membership(0.25 * lim, 0.75 * lim))
    raise ParameterError(f"--preset = {name!r}: unknown; allowed: paper, physical")


PRESETS = ("paper", "physical")


# --------------------------------------------------------------------------------- scaling
@dataclass(frozen=True)
class _Scaled:
    A: np.ndarray
    B: np.ndarray
    E: np.ndarray
    C_acc: np.ndarray
    D_acc: np.ndarray
    C_defl: np.ndarray
    S: np.ndarray  # x = S x_scaled
    su: float  # u = su u_scaled
    t0: float  # the solver's t is gamma^2/(4 t0); E is divided by sqrt(t0)


def _scale(r: Realization) -> _Scaled:
    """Balance the states by the disturbance Gramian of the (stable) passive design model."""
    W = sla.solve_continuous_lyapunov(r.A, -r.B_w @ r.B_w.T)
    s = np.sqrt(np.clip(np.diag(W), 1e-16, None))
    S = np.diag(s)
    Si = np.diag(1 / s)
    su = FORCE_SCALE_N
    t0 = DISTURBANCE_SCALE
    return _Scaled(Si @ r.A @ S, Si @ r.B_u * su, Si @ r.B_w / np.sqrt(t0), r.C_accel @ S,
                   r.D_accel * su, r.C_deflection @ S, S, su, t0)


# --------------------------------------------------------------------------------- assembly
class _NumpyBlocks:
    """``xp`` for numpy assembly: ``bmat`` as ``np.block`` (np.bmat would return np.matrix)."""

    bmat = staticmethod(np.block)


_NP = _NumpyBlocks()


def _rows(sc: _Scaled, spec: HinfSpec, lam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Performance rows of one rule: corner acceleration where lambda = 1; where lambda = 0 the
    weighted deflection (per-rule Q) or no row at all (common Q, where the deflection bound is a
    property of Q alone and the LMI is the stability/saturation one)."""
    wd = 0.0 if spec.common_lyapunov else spec.deflection_weight_per_s2
    rc = np.where(lam[:, None] == 1, sc.C_acc, wd * sc.C_defl)
    rd = np.where(lam[:, None] == 1, sc.D_acc, 0.0)
    return rc, rd


def _hinf_lmi(xp, sc: _Scaled, spec: HinfSpec, AQ, Q, Y, t, psiQ):
    """LMI (26) for one performance row ``psiQ = psi Q`` (1 x n); ``t`` is gamma^2/(4 t0)."""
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


def _rattle_lmi(xp, sc: _Scaled, spec: HinfSpec, Q, i: int, rho: float):
    """LMI (27), congruence-scaled by diag(1, 1/delta): ``[[-1, sqrt(rho)/delta phi Q], [., -Q]]``."""
    a = np.sqrt(rho) / spec.delta_m * (sc.C_defl[i:i + 1] @ Q)
    return xp.bmat([[-np.eye(1), a], [a.T, -Q]])


def _force_lmi(xp, sc: _Scaled, spec: HinfSpec, Q, Y, i: int, rho: float):
    """LMI (28), congruence-scaled by diag(1, 1/sigma): ``[[-1, sqrt(rho)/sigma Y_i], [., -Q]]``."""
    a = np.sqrt(rho) / (spec.sigma_n / sc.su) * Y[i:i + 1]
    return xp.bmat([[-np.eye(1), a], [a.T, -Q]])


def _congruence_normalized(L: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """``T' L T`` with ``T = diag(1, Q^-1/2)`` for an LMI ``[[-1, a], [a', -Q]]``: same inertia
    (Sylvester), and the largest eigenvalue becomes ``|a Q^-1/2| - 1``, free of Q's scale."""
    w, V = np.linalg.eigh(Q)
    T = np.eye(L.shape[0])
    T[1:, 1:] = V @ np.diag(w ** -0.5) @ V.T
    return T.T @ L @ T


def _lmis_numpy(sc: _Scaled, spec: HinfSpec, rules: np.ndarray, Qs: list[np.ndarray],
                Ys: np.ndarray, ts: np.ndarray, rho: float):
    """Every LMI (26)-(28) of every rule and corner, as (label, matrix): 192 in all. (27) and (28)
    come congruence-normalized (:func:`_congruence_normalized`)."""
    out = []
    for j, lam in enumerate(rules):
        Q = Qs[0] if len(Qs) == 1 else Qs[j]
        rc, rd = _rows(sc, spec, lam)
        AQ = sc.A @ Q
        for i in range(4):
            psiQ = rc[i:i + 1] @ Q + rd[i:i + 1] @ Ys[j]
            out.append((f"(26) rule {j + 1} corner {i + 1}", _hinf_lmi(_NP, sc, spec, AQ, Q, Ys[j], ts[j], psiQ)))
        for i in range(4):
            if lam[i] == 0 or len(Qs) == 1:  # with a common Q every corner's rattle bound binds
                out.append((f"(27) rule {j + 1} corner {i + 1}",
                            _congruence_normalized(_rattle_lmi(_NP, sc, spec, Q, i, rho), Q)))
        for i in range(4):
            out.append((f"(28) rule {j + 1} corner {i + 1}",
                        _congruence_normalized(_force_lmi(_NP, sc, spec, Q, Ys[j], i, rho), Q)))
    return out


# --------------------------------------------------------------------------------- result
@dataclass
class Design:
    """Gains plus everything needed to check and reuse them (the ``info`` record)."""

    gains: np.ndarray  # (R,4,n) in SI: u [N] = K x_design
    gamma: float
    lyapunov: np.ndarray  # P (n,n) or (R,n,n), SI
    realization: Realization
    spec: HinfSpec
    rho: float
    status: str
    solver: str
    solve_time_s: float
    scaling: np.ndarray  # diag of S
    certificate: dict[str, Any] = field(default_factory=dict)
    iterations: list[dict[str, float]] = field(default_factory=list)
    rule_gammas: np.ndarray | None = None  # each rule's own bound over its rows
    gamma_joint: float | None = None  # the paper's joint gamma (common Q, acceleration rows)

    @property
    def certified(self) -> bool:
        return bool(self.certificate.get("certified", False))

    def to_json(self, vehicle: VehicleParams) -> dict[str, Any]:
        r = self.realization
        return {
            "format": "suspension-design/1",
            "states": list(r.states), "disturbance": list(r.disturbance),
            "corners": ["FR", "FL", "RR", "RL"],
            "A": r.A.tolist(), "B_u": r.B_u.tolist(), "B_w": r.B_w.tolist(),
            "C_accel": r.C_accel.tolist(), "D_accel": r.D_accel.tolist(),
            "C_deflection": r.C_deflection.tolist(),
            "rules": [list(x) for x in self.spec.rules],
            "gains": self.gains.tolist(), "gamma": self.gamma, "gamma_squared": self.gamma ** 2,
            "gamma_joint": self.gamma_joint,
            "rule_gammas": None if self.rule_gammas is None else self.rule_gammas.tolist(),
            "lyapunov": self.lyapunov.tolist(), "common_lyapunov": self.spec.common_lyapunov,
            "rho": self.rho, "solver": self.solver, "status": self.status,
            "solve_time_s": self.solve_time_s, "scaling": self.scaling.tolist(),
            "certificate": self.certificate, "iterations": self.iterations,
            "preset": self.spec.to_dict(), "vehicle": vehicle.to_dict(),
        }


def spec_hash(vehicle: VehicleParams, spec: HinfSpec) -> str:
    blob = json.dumps({"v": vehicle.to_dict(), "s": spec.to_dict(), "fmt": 1}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


# --------------------------------------------------------------------------------- solve
def _cvx_solve(prob, spec: HinfSpec) -> tuple[str, float]:
    import warnings

    import cvxpy as cp

    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "may be inaccurate": the status says so
        solvers = ["CLARABEL", "SCS"] if spec.solver == "CLARABEL" else ["SCS"]
        if "CLARABEL" not in cp.installed_solvers():
            solvers = ["SCS"]  # the fallback; its answer is certified like any other
        status = "not solved"
        for name in solvers:
            try:
                if name == "CLARABEL":
                    prob.solve(solver="CLARABEL", tol_gap_abs=SOLVER_TOL, tol_gap_rel=SOLVER_TOL,
                               tol_feas=SOLVER_TOL, tol_ktratio=1e-5)
                else:
                    prob.solve(solver="SCS", eps=SOLVER_TOL, max_iters=100000)
                status = prob.status if name == "CLARABEL" else f"{prob.status} (SCS)"
                break
            except cp.error.SolverError as exc:
                status = f"solver_error ({str(exc).split('.')[0]})"
                if name == "CLARABEL" and not spec.fallback:
                    break
    return status, time.perf_counter() - t0


_OK = ("optimal", "optimal (SCS)")


def _stage1(sc: _Scaled, spec: HinfSpec, rules: np.ndarray, rho: float, *, hinf: bool = True,
            rattle: bool = True, force: bool = True, free: str | None = None,
            fixed_t: float | None = None):
    """The joint common-Q problem reduced to one gain: every corner row that any rule weights,
    every corner's rattle bound, every force bound (see module docs: this has the same optimal
    gamma as the 16-rule problem). ``free`` = 'delta' or 'sigma' minimizes that bound instead;
    ``fixed_t`` makes it a feasibility problem at that level of gamma^2/(4 t0)."""
    import cvxpy as cp

    n = sc.A.shape[0]
    m2 = 2 * spec.margin
    Q = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((4, n))
    t = cp.Variable(nonneg=True) if fixed_t is None else fixed_t
    cons = [Q >> m2 * np.eye(n)]
    AQ = sc.A @ Q
    rows = [i for i in range(4) if np.any(rules[:, i] == 1)] if hinf else []
    for i in rows or [None]:
        psiQ = (sc.C_acc[i:i + 1] @ Q + sc.D_acc[i:i + 1] @ Y) if i is not None else np.zeros((1, n))
        cons.append(_hinf_lmi(cp, sc, spec, AQ, Q, Y, t, psiQ) << -m2 * np.eye(n + 9))
    bound = cp.Variable(nonneg=True) if free else None
    if rattle:
        for i in range(4):
            # (27) in its Schur form rho phi Q phi' <= delta^2 (Q > 0): linear in Q and far better
            # conditioned than the LMI, which the solver fails on once the bound binds. The slack
            # RATTLE_SLACK leaves the LMI itself a margin, which the certificate checks.
            quad = rho * (sc.C_defl[i:i + 1] @ Q @ sc.C_defl[i:i + 1].T)
            cons.append(quad <= bound if free == "delta" else quad <= (1 - RATTLE_SLACK) * spec.delta_m ** 2)
    if force:  # the four bounds (28) merged: Z >= y Q^-1 y', diag Z <= 1 (or <= sigma^2)
        Z = cp.Variable((4, 4), symmetric=True)
        scale = np.sqrt(rho) if free == "sigma" else np.sqrt(rho) / (spec.sigma_n / sc.su)
        cons.append(cp.bmat([[Z, scale * Y], [scale * Y.T, Q]]) >> 0)
        cons.append(cp.diag(Z) <= (bound if free == "sigma" else 1 - m2))
    objective = bound if free else (t if fixed_t is None else cp.Constant(0.0))
    prob = cp.Problem(cp.Minimize(objective), cons)
    status, wall = _cvx_solve(prob, spec)
    if status not in _OK:
        return None, status, wall
    tval = fixed_t if fixed_t is not None else (float(t.value) if t.value is not None else None)
    return {"Q": Q.value, "Y": Y.value, "t": tval,
            "bound": float(bound.value) if free else None}, status, wall


def _stage2(sc: _Scaled, spec: HinfSpec, rules: np.ndarray, rho: float, Q: np.ndarray,
            Y1: np.ndarray, t1: float):
    """Per-rule gains with the common Q fixed: rule j minimizes its own bound t_j over its
    acceleration rows. Always feasible: the joint gain ``Y1`` satisfies every rule's LMIs.

    The rules are independent problems; they are solved on one thread per core (Clarabel releases
    the GIL), each thread with its own cvxpy problem, so the result does not depend on scheduling.
    """
    import os
    from concurrent.futures import ThreadPoolExecutor

    import cvxpy as cp

    n = sc.A.shape[0]
    m2 = 2 * spec.margin
    AQ = sc.A @ Q
    w, V = np.linalg.eigh(Q)
    Qinv_half = V @ np.diag(w ** -0.5) @ V.T
    k = np.sqrt(rho) / (spec.sigma_n / sc.su)

    def solve_rules(indices: list[int]) -> list[tuple[int, np.ndarray, float, str, float]]:
        Y = cp.Variable((4, n))
        t = cp.Variable(nonneg=True)
        rcQ = cp.Parameter((4, n))
        rd = cp.Parameter((4, 4))
        cons = []
        for i in range(4):
            psiQ = rcQ[i:i + 1, :] + rd[i:i + 1, :] @ Y
            cons.append(_hinf_lmi(cp, sc, spec, AQ, Q, Y, t, psiQ) << -m2 * np.eye(n + 9))
        for i in range(4):  # (28) with Q fixed is a second-order cone
            cons.append(cp.norm(k * Y[i, :] @ Qinv_half) <= np.sqrt(1 - 2 * m2))
        prob = cp.Problem(cp.Minimize(t), cons)
        out = []
        for j in indices:
            c, d = _rows(sc, spec, rules[j])
            rcQ.value, rd.value = c @ Q, d
            status, dt = _cvx_solve(prob, spec)
            ok = status in _OK
            out.append((j, Y.value.copy() if ok else None, float(t.value) if ok else np.nan, status, dt))
        return out

    todo = [j for j, lam in enumerate(rules) if np.any(lam == 1)]
    threads = max(1, min(os.cpu_count() or 1, 4, len(todo)))
    parts = [todo[i::threads] for i in range(threads)]
    t0 = time.perf_counter()
    with ThreadPoolExecutor(threads) as pool:
        results = [r for part in pool.map(solve_rules, parts) for r in part]
    wall = time.perf_counter() - t0
    by_rule = {j: (Yj, tj, st) for j, Yj, tj, st, _ in results}
    Ys, ts, statuses = [], [], []
    for j in range(len(rules)):
        if j not in by_rule:  # no row to minimize: the joint gain is as good as any
            Ys.append(Y1.copy())
            ts.append(t1)
            statuses.append("joint gain")
            continue
        Yj, tj, st = by_rule[j]
        statuses.append(st)
        if Yj is None:
            return None, statuses, wall
        Ys.append(Yj)
        ts.append(tj)
    return (np.array(Ys), np.array(ts)), statuses, wall


def _per_rule(sc: _Scaled, spec: HinfSpec, rules: np.ndarray, rho: float):
    """The paper's own form: each rule its own Q_j, Y_j, t_j (blends then not certified)."""
    import cvxpy as cp

    n = sc.A.shape[0]
    m2 = 2 * spec.margin
    Q = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((4, n))
    t = cp.Variable(nonneg=True)
    rc = cp.Parameter((4, n))
    rd = cp.Parameter((4, 4))
    on = cp.Parameter(4, nonneg=True)  # 1 where the corner's rattle bound applies (lambda = 0)
    AQ = sc.A @ Q
    cons = [Q >> m2 * np.eye(n)]
    for i in range(4):
        psiQ = rc[i:i + 1, :] @ Q + rd[i:i + 1, :] @ Y
        cons.append(_hinf_lmi(cp, sc, spec, AQ, Q, Y, t, psiQ) << -m2 * np.eye(n + 9))
        a = on[i] * (np.sqrt(rho) / spec.delta_m * (sc.C_defl[i:i + 1] @ Q))
        cons.append(cp.bmat([[-np.eye(1), a], [a.T, -Q]]) << -m2 * np.eye(n + 1))
    Z = cp.Variable((4, 4), symmetric=True)
    k = np.sqrt(rho) / (spec.sigma_n / sc.su)
    cons += [cp.bmat([[Z, k * Y], [k * Y.T, Q]]) >> 0, cp.diag(Z) <= 1 - m2]
    prob = cp.Problem(cp.Minimize(t), cons)
    Qs, Ys, ts, statuses, wall = [], [], [], [], 0.0
    for lam in rules:
        c, d = _rows(sc, spec, lam)
        rc.value, rd.value, on.value = c, d, (lam == 0).astype(float)
        status, dt = _cvx_solve(prob, spec)
        wall += dt
        statuses.append(status)
        if status not in _OK + ("optimal_inaccurate",):  # the certificate has the last word
            return None, statuses, wall
        Qs.append(Q.value.copy())
        Ys.append(Y.value.copy())
        ts.append(float(t.value))
    return (np.array(Qs), np.array(Ys), np.array(ts)), statuses, wall


def _bisect_rho(sc: _Scaled, spec: HinfSpec, rules: np.ndarray, vehicle: VehicleParams,
                r: Realization, iterations: list, rel_tol: float = 0.005, force: bool = True):
    """Smallest gamma^2 (to ``rel_tol``) whose LMIs are feasible with rho = gamma^2/4 * energy.

    Then V(x(t)) <= gamma^2/4 * integral |w|^2 <= rho on every road of that energy (eq. 38), so the
    rattle and force bounds hold there. Each step is a feasibility problem at fixed gamma^2.
    """
    total = 0.0

    def feasible(g2: float):
        nonlocal total
        rho = g2 / 4 * spec.road_energy
        sol, status, wall = _stage1(sc, spec, rules, rho, fixed_t=g2 / (4 * sc.t0), force=force)
        total += wall
        iterations.append({"gamma_squared": g2, "rho": rho, "feasible": sol is not None, "status": status})
        return sol, rho

    base, status, wall = _stage1(sc, spec, rules, 1e-12)  # no rattle/force: a lower bound
    total += wall
    if base is None:
        raise DesignError(f"LMIs infeasible even without the rattle and force bounds (solver status"
                          f" {status!r}). " + diagnose(vehicle, spec, r, 1e-12)["summary"])
    lo = 4 * base["t"] * sc.t0
    hi = lo * 1.02
    best = None
    for _ in range(8):
        sol, rho = feasible(hi)
        if sol is not None:
            best = (hi, sol, rho)
            break
        lo, hi = hi, hi * 1.5
    if best is None:
        msg = (f"no gamma^2 up to {hi:.4g} makes the LMIs feasible with rho = gamma^2/4 * road energy"
               f" ({spec.road_energy:.4g} m^2/s).")
        if force:  # is the rattle bound alone satisfiable? then the force bound is to blame
            try:
                rho_r, _, _ = _bisect_rho(sc, spec, rules, vehicle, r, [], rel_tol=0.05, force=False)
            except DesignError:
                raise DesignError(msg + " Diagnosis: the rattle-space bound (27) alone is infeasible"
                                  " for every gamma; more rattle space (delta) or a road of less"
                                  " energy is needed.") from None
            g2 = 4 * rho_r / spec.road_energy
            d = diagnose(vehicle, spec, r, rho_r, gamma_squared=g2)
            raise DesignError(msg + f" The rattle bound (27) alone is feasible from gamma^2 ="
                              f" {g2:.4g}; there " + d["summary"][len("Diagnosis: "):]
                              .replace("infeasible", "infeasible", 1) + " Diagnosis: the force bound"
                              " (28) makes them infeasible.")
        raise DesignError(msg)
    while best[0] - lo > rel_tol * best[0]:
        mid = 0.5 * (lo + best[0])
        sol, rho = feasible(mid)
        if sol is not None:
            best = (mid, sol, rho)
        else:
            lo = mid
    return best[2], best[1], total


def synthesize(vehicle: VehicleParams | None = None, spec: HinfSpec | None = None,
               realization: Realization | None = None) -> Design:
    """Solve the LMIs and certify the result (the ``info`` record is the returned Design).

    Common Q (default): stage 1 solves the joint problem for ``gamma`` and ``Q``; stage 2 gives
    each rule its gain. Per-rule Q: 16 independent problems. Raises :class:`DesignError` with a
    diagnosis when the LMIs are infeasible or the realization is not stabilizable.
    """
    vehicle = vehicle or VehicleParams()
    spec = spec or HinfSpec()
    r = realization or FullCar(vehicle).design(spec.road_filter_rad_s)
    bad = pbh_uncontrollable_modes(r.A, r.B_u)
    if bad:
        raise DesignError(f"realization {r.name!r} is not stabilizable: the PBH rank of [A - sI, B]"
                          f" drops at s = {', '.join(f'{b.real:.3g}' for b in bad)}; no gain moves"
                          f" these modes, so the strict LMIs have no solution")
    rules = np.array(spec.rules, dtype=float)
    sc = _scale(r)
    iterations: list[dict[str, float]] = []
    total = 0.0
    gamma_joint = None
    if spec.rho is not None:
        rho = spec.rho
    else:
        rho, sol, total = _bisect_rho(sc, spec, rules, vehicle, r, iterations)
    status = "optimal"
    if spec.common_lyapunov:
        if spec.rho is not None:
            sol, status, wall = _stage1(sc, spec, rules, rho)
            total += wall
            if sol is None:
                raise DesignError(f"LMIs infeasible (solver status {status!r}). "
                                  + diagnose(vehicle, spec, r, rho)["summary"])
        gamma_joint = float(np.sqrt(4 * sol["t"] * sc.t0))
        Qc = sol["Q"]
        res, statuses, wall = _stage2(sc, spec, rules, rho, Qc, sol["Y"], sol["t"])
        total += wall
        if res is None:
            raise DesignError(f"per-rule gains: solver status {statuses[-1]!r} at rule {len(statuses)}")
        Ys, ts = res
        Qv = np.array([Qc])
    else:
        res, statuses, wall = _per_rule(sc, spec, rules, rho)
        total += wall
        status = "optimal" if all(x == "optimal" for x in statuses) else "optimal_inaccurate"
        if res is None:
            raise DesignError(f"rule {len(statuses)}: LMIs infeasible (solver status {statuses[-1]!r}). "
                              + diagnose(vehicle, spec, r, rho)["summary"])
        Qv, Ys, ts = res
    S = sc.S
    Si = np.linalg.inv(S)
    gains = np.array([Ys[j] @ np.linalg.inv(Qv[0 if spec.common_lyapunov else j]) for j in range(len(rules))])
    gains_si = sc.su * gains @ Si  # u = su K~ S^-1 x
    P_si = np.array([Si @ np.linalg.inv(Q) @ Si for Q in Qv])
    gammas = np.sqrt(4 * ts * sc.t0)
    design = Design(gains_si, float(gammas.max()), P_si[0] if spec.common_lyapunov else P_si, r, spec,
                    rho, status, spec.solver, total, np.diag(S).copy(), iterations=iterations,
                    rule_gammas=gammas, gamma_joint=gamma_joint)
    design.certificate = certify(design)
    return design


# --------------------------------------------------------------------------------- certificate
def hinf_norm(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray | None = None,
              rtol: float = 1e-6) -> float:
    """H-infinity norm of a stable system by Hamiltonian bisection (Boyd-Balakrishnan style).

    Independent of any LMI: a level ``g`` is exceeded iff the Hamiltonian of ``g`` has an
    imaginary-axis eigenvalue.
    """
    if D is None:
        D = np.zeros((C.shape[0], B.shape[1]))
    if np.max(np.linalg.eigvals(A).real) >= 0:
        return np.inf
    w = np.r_[0.0, np.logspace(-2, 4, 400)]
    # the lower bound from a frequency grid, all 401 solves in one batched call (a loop of small
    # solves was most of the time of certify)
    G = C @ np.linalg.solve(1j * w[:, None, None] * np.eye(A.shape[0]) - A, B) + D
    lo = float(np.linalg.svd(G, compute_uv=False)[:, 0].max())
    lo = max(lo, np.linalg.norm(D, 2))
    hi = 2 * lo + 1e-12
    def exceeds(g: float) -> bool:
        R = g * g * np.eye(D.shape[1]) - D.T @ D
        Ri = np.linalg.inv(R)
        H = np.block([[A + B @ Ri @ D.T @ C, B @ Ri @ B.T],
                      [-C.T @ (np.eye(C.shape[0]) + D @ Ri @ D.T) @ C, -(A + B @ Ri @ D.T @ C).T]])
        ev = np.linalg.eigvals(H)
        return bool(np.any(np.abs(ev.real) < 1e-7 * max(1.0, np.abs(ev).max())))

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
       is within that rule's bound gamma_j / 2; 6. the gains are finite.
    """
    spec = design.spec
    r = design.realization
    rules = np.array(spec.rules, dtype=float)
    sc = _scale(r)
    S = sc.S
    Ps = [design.lyapunov] if spec.common_lyapunov else list(design.lyapunov)
    Qs = [np.linalg.inv(S @ p @ S) for p in Ps]  # scaled Q
    Ks = design.gains @ S / sc.su  # scaled gains
    gammas = design.rule_gammas if design.rule_gammas is not None else np.full(len(rules), design.gamma)
    Ys = np.array([Ks[j] @ (Qs[0] if len(Qs) == 1 else Qs[j]) for j in range(len(rules))])
    ts = gammas ** 2 / (4 * sc.t0)
    checks: dict[str, dict[str, Any]] = {}
    worst, where = -np.inf, ""
    lmis = _lmis_numpy(sc, spec, rules, Qs, Ys, ts, design.rho)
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
    if len(rules) > 1:
        rng = np.random.default_rng(seed)
        w = rng.dirichlet(np.full(len(rules), 0.3), size=n_blends)
        K = np.tensordot(w, design.gains, axes=1)  # (n_blends, 4, n): every blend in one batched call
        bmax = float(np.linalg.eigvals(r.A + r.B_u @ K).real.max())
        checks["random_blends_stable"] = {"figure": bmax, "samples": n_blends, "passed": bool(bmax < 0)}
    worst_ratio, where = 0.0, ""
    wd = 0.0 if spec.common_lyapunov else spec.deflection_weight_per_s2
    for j, lam in enumerate(rules):
        for i in range(4):
            if lam[i] == 1:
                C = r.C_accel[i:i + 1] + r.D_accel[i:i + 1] @ design.gains[j]
            elif wd > 0:
                C = wd * r.C_deflection[i:i + 1]
            else:
                continue
            nrm = hinf_norm(Acl[j], r.B_w, C)
            ratio = nrm / (gammas[j] / 2)
            if ratio > worst_ratio:
                worst_ratio, where = ratio, f"rule {j + 1} corner {i + 1}: {nrm:.5g} vs {gammas[j] / 2:.5g}"
    checks["hinf_within_bound"] = {"figure": worst_ratio, "where": where,
                                   "passed": bool(worst_ratio <= 1 + 1e-6)}
    checks["gains_finite"] = {"figure": float(np.abs(design.gains).max()),
                              "passed": bool(np.all(np.isfinite(design.gains)))}
    failed = [k for k, v in checks.items() if not v["passed"]]
    out: dict[str, Any] = {"certified": not failed, "failed": failed, "checks": checks}
    if not spec.common_lyapunov:
        out["note"] = "per-rule Lyapunov matrices: a PDC blend of the gains is not covered by the LMIs"
    return out


# --------------------------------------------------------------------------------- diagnostics
def _min_bound(sc: _Scaled, spec: HinfSpec, rules: np.ndarray, rho: float, fixed_t: float | None,
               field_name: str, rel_tol: float = 0.05) -> float | None:
    """Smallest ``delta_m`` or ``sigma_n`` that makes the LMIs feasible, by bisection on
    feasibility problems (minimizing the bound directly is numerically fragile once it binds)."""
    asked = getattr(spec, field_name)

    def ok(v: float) -> bool:
        return _stage1(sc, replace(spec, **{field_name: v}), rules, rho, fixed_t=fixed_t)[0] is not None

    if ok(asked):  # feasible as asked: shrink until it is not
        hi, lo = asked, asked / 4
        for _ in range(10):
            if not ok(lo):
                break
            hi, lo = lo, lo / 4
        else:
            return float(lo)
    else:  # grow until it is
        lo, hi = asked, asked * 4
        for _ in range(10):
            if ok(hi):
                break
            lo, hi = hi, hi * 4
        else:
            return None
    while hi - lo > rel_tol * hi:  # geometric bisection: lo infeasible, hi feasible
        mid = float(np.sqrt(lo * hi))
        if ok(mid):
            hi = mid
        else:
            lo = mid
    return float(hi)


def diagnose(vehicle: VehicleParams | None, spec: HinfSpec, realization: Realization | None = None,
             rho: float | None = None, gamma_squared: float | None = None) -> dict[str, Any]:
    """Which family makes the LMIs infeasible, and what bound would restore feasibility.

    Drops the rattle (27) and force (28) families in turn (the H-infinity family (26) cannot be
    infeasible through gamma, which is free, only through the saturation sector), and computes the
    smallest feasible ``delta`` (with (28) kept) and ``sigma`` (with (27) kept). With
    ``gamma_squared`` given (rho taken from the road), gamma is held there: feasibility problems.
    """
    vehicle = vehicle or VehicleParams()
    r = realization or FullCar(vehicle).design(spec.road_filter_rad_s)
    rules = np.array(spec.rules, dtype=float)
    sc = _scale(r)
    if rho is None:
        rho = spec.rho if spec.rho is not None else spec.road_energy / 4
    ft = None if gamma_squared is None else gamma_squared / (4 * sc.t0)
    out: dict[str, Any] = {"rho": rho, "gamma_squared": gamma_squared}

    def ok(**kw) -> bool:
        return _stage1(sc, spec, rules, rho, fixed_t=ft, **kw)[0] is not None

    out["feasible_as_asked"] = ok()
    out["feasible_without_rattle"] = ok(rattle=False)
    out["feasible_without_force"] = ok(force=False)
    out["feasible_stability_only"] = ok(hinf=False, rattle=False, force=False)
    out["min_delta_m"] = _min_bound(sc, spec, rules, rho, ft, "delta_m")
    out["min_sigma_n"] = _min_bound(sc, spec, rules, rho, ft, "sigma_n")
    parts = []
    if out["feasible_as_asked"]:
        parts.append("feasible as asked")
    elif not out["feasible_stability_only"]:
        parts.append("not even stability under the saturation sector is feasible: raise epsilon or kappa")
    elif out["feasible_without_rattle"] and not out["feasible_without_force"]:
        parts.append("the rattle-space bound (27) makes them infeasible")
    elif out["feasible_without_force"] and not out["feasible_without_rattle"]:
        parts.append("the force bound (28) makes them infeasible")
    elif out["feasible_without_force"] and out["feasible_without_rattle"]:
        parts.append("(27) and (28) are each feasible alone but not together")
    else:
        parts.append("infeasible with either (27) or (28) dropped")
    if out["min_delta_m"] is not None:
        parts.append(f"smallest feasible delta = {out['min_delta_m']:.4g} m (asked {spec.delta_m:g} m)")
    if out["min_sigma_n"] is not None:
        parts.append(f"smallest feasible sigma = {out['min_sigma_n']:.4g} N (asked {spec.sigma_n:g} N)")
    out["summary"] = "Diagnosis: " + "; ".join(parts) + "."
    return out


# --------------------------------------------------------------------------------- files
DESIGN_FORMAT = "suspension-design/1"
#: A file's matrix entry may differ from the vehicle's by this fraction of that matrix's largest entry
#: (JSON round-trips floats exactly; this leaves room only for BLAS rounding on another machine).
MATCH_RTOL = 1e-9
#: Vehicle fields the design does not depend on: they switch or shape the simulation's nonlinear
#: effects only. Every other field of the vehicle a file records must equal the run's.
SIMULATION_ONLY_FIELDS = ("bump_stops", "tyre_liftoff", "bumpstop_stiffness_npm", "bumpstop_damping_nspm",
                          "gravity_mps2")
_MATRICES = ("A", "B_u", "B_w", "C_accel", "D_accel", "C_deflection")
_DESIGN_KEYS = ("states", "disturbance", "corners", *_MATRICES, "rules", "gains", "gamma", "gamma_squared",
                "gamma_joint", "rule_gammas", "lyapunov", "common_lyapunov", "rho", "solver", "status",
                "solve_time_s", "scaling", "certificate", "iterations", "preset", "vehicle", "format")


def _finite_or_none(obj: Any) -> Any:
    """``obj`` with every non-finite float replaced by None (strict JSON has no NaN or Infinity)."""
    if isinstance(obj, float):
        return obj if np.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite_or_none(v) for v in obj]
    return obj


def save_design(design: Design, vehicle: VehicleParams, path: str | Path) -> None:
    """Write the design JSON atomically, as strict JSON: a non-finite figure (the H-infinity norm of an
    unstable loop in a failed certificate) is written as null, and such a file is refused on load."""
    from suspension.outputs import atomic_write_text

    data = _finite_or_none(design.to_json(vehicle))
    atomic_write_text(path, json.dumps(data, indent=1, allow_nan=False) + "\n")


class _File:
    """Field checks of one design file; every refusal names the file, the key and the value."""

    def __init__(self, where: str) -> None:
        self.where = where

    def error(self, text: str) -> DesignFileError:
        return DesignFileError(f"design file {self.where!r}: {text}")

    def bad(self, key: str, value: Any, must: str) -> DesignFileError:
        return self.error(f"{key} = {_short(value)}: must be {must}")

    def number(self, value: Any, key: str, *, optional: bool = False, lo: float = 0.0,
               strict: bool = True) -> float | None:
        if optional and value is None:
            return None
        ok = _is_number(value) and np.isfinite(value) and (value > lo if strict else value >= lo)
        if not ok:
            rel = ">" if strict else ">="
            raise self.bad(key, value, f"{'null or ' if optional else ''}a finite number {rel} {lo:g}")
        return float(value)

    def strings(self, value: Any, key: str, length: int | tuple[int, ...]) -> list[str]:
        lengths = (length,) if isinstance(length, int) else length
        if (not isinstance(value, list) or len(value) not in lengths
                or not all(isinstance(x, str) and x for x in value) or len(set(value)) != len(value)):
            raise self.bad(key, value, f"a list of {' or '.join(map(str, lengths))} distinct names")
        return value

    def array(self, value: Any, key: str, shape: tuple[int, ...], what: str) -> np.ndarray:
        """A nested list of finite numbers of exactly ``shape`` (``what`` names the axes)."""
        must = f"a {' x '.join(map(str, shape))} array ({what}) of finite numbers"
        if not isinstance(value, list):
            raise self.bad(key, value, must)
        try:
            a = np.array(value, dtype=object)
        except ValueError:
            a = None
        if a is None or any(isinstance(x, list) for x in a.flat):  # rows of different lengths
            raise self.error(f"{key} = a ragged list: must be {must}")
        if a.shape != shape:  # the shape, not a screenful of numbers
            raise self.error(f"{key} = a {' x '.join(map(str, a.shape))} list: must be {must}")
        for idx in np.ndindex(shape):
            x = a[idx]
            if not (_is_number(x) and np.isfinite(x)):
                raise self.bad(f"{key}{list(idx)}", x, "a finite number")
        return a.astype(float)


def _no_constant(name: str) -> None:
    raise ValueError(f"{name} is not a JSON number")


def _read_design(data: dict[str, Any], where: str) -> tuple[Design, VehicleParams]:
    """Rebuild the :class:`Design` a file holds, checking every field's type and shape first.

    The stored certificate is read (its verdict is compared later) but not trusted; the returned
    design has an empty certificate.
    """
    f = _File(where)
    missing = [k for k in _DESIGN_KEYS if k not in data]
    if missing:
        raise f.error(f"missing key {missing[0]!r}")
    unknown = sorted(set(data) - set(_DESIGN_KEYS))
    if unknown:
        raise f.error(f"{unknown[0]!r}: unknown key; a design file has the keys {', '.join(_DESIGN_KEYS)}")
    if data["format"] != DESIGN_FORMAT:
        raise f.bad("format", data["format"], repr(DESIGN_FORMAT))
    states = f.strings(data["states"], "states", (14, 18))
    n = len(states)
    disturbance = f.strings(data["disturbance"], "disturbance", 4)
    if data["corners"] != list(CORNERS):
        raise f.bad("corners", data["corners"], f"{list(CORNERS)}")
    shapes = {"A": ((n, n), "states x states"), "B_u": ((n, 4), "states x forces"),
              "B_w": ((n, 4), "states x disturbances"), "C_accel": ((4, n), "corners x states"),
              "D_accel": ((4, 4), "corners x forces"), "C_deflection": ((4, n), "corners x states")}
    mats = {k: f.array(data[k], k, *shapes[k]) for k in _MATRICES}
    try:
        spec = HinfSpec.from_dict(data["preset"], "preset")
        check_rules(data["rules"], "rules")
        vehicle = VehicleParams.from_dict(data["vehicle"])
    except ParameterError as exc:  # the spec's, the rules' and the vehicle's own checks, named
        raise f.error(str(exc)) from None
    rules = [tuple(int(v) for v in r) for r in data["rules"]]
    if rules != [tuple(r) for r in spec.rules]:
        raise f.bad("rules", data["rules"], f"the rules of preset.rules ({_short([list(r) for r in spec.rules])})")
    R = len(rules)
    gains = f.array(data["gains"], "gains", (R, 4, n), "rules x corners x states")
    if data["common_lyapunov"] is not spec.common_lyapunov:
        raise f.bad("common_lyapunov", data["common_lyapunov"], f"preset.common_lyapunov = {spec.common_lyapunov}")
    if spec.common_lyapunov:
        P = f.array(data["lyapunov"], "lyapunov", (n, n), "states x states")
    else:
        P = f.array(data["lyapunov"], "lyapunov", (R, n, n), "rules x states x states")
    asym = float(np.abs(P - np.swapaxes(P, -1, -2)).max())
    if asym > MATCH_RTOL * float(np.abs(P).max()):
        raise f.error(f"lyapunov: not symmetric (largest |P - P'| = {asym:.3g}, largest |P| ="
                      f" {np.abs(P).max():.3g}): must be symmetric within {MATCH_RTOL:g} of its largest entry")
    gamma = f.number(data["gamma"], "gamma")
    g2 = f.number(data["gamma_squared"], "gamma_squared")
    if abs(g2 - gamma ** 2) > 1e-9 * gamma ** 2:
        raise f.bad("gamma_squared", g2, f"gamma^2 = {gamma ** 2!r}")
    rule_gammas = None
    if data["rule_gammas"] is not None:
        rule_gammas = f.array(data["rule_gammas"], "rule_gammas", (R,), "rules")
        if not np.all(rule_gammas > 0):
            raise f.bad("rule_gammas", data["rule_gammas"], "positive numbers")
        if abs(gamma - rule_gammas.max()) > 1e-9 * gamma:  # gamma is the bound every rule is held to
            raise f.bad("gamma", gamma, f"the largest of rule_gammas ({rule_gammas.max()!r})")
    gamma_joint = f.number(data["gamma_joint"], "gamma_joint", optional=True)
    rho = f.number(data["rho"], "rho")
    if spec.rho is not None and rho != spec.rho:
        raise f.bad("rho", rho, f"preset.rho = {spec.rho!r}")
    if spec.rho is None and rho < gamma ** 2 / 4 * spec.road_energy * (1 - 1e-9):
        # eq. (38): the ellipsoid level that guarantees the bounds on a road of that energy
        raise f.bad("rho", rho, f">= gamma^2/4 * preset.road_energy = {gamma ** 2 / 4 * spec.road_energy:.6g}")
    for k in ("solver", "status"):
        if not isinstance(data[k], str):
            raise f.bad(k, data[k], "a string")
    solve_time = f.number(data["solve_time_s"], "solve_time_s", strict=False)
    scaling = f.array(data["scaling"], "scaling", (n,), "states")
    if not isinstance(data["iterations"], list) or not all(isinstance(x, dict) for x in data["iterations"]):
        raise f.bad("iterations", data["iterations"], "a list of objects")
    cert = data["certificate"]
    if not isinstance(cert, dict):
        raise f.bad("certificate", cert, "an object with certified (true or false), failed and checks")
    if "certified" not in cert:
        raise f.error("certificate.certified: missing")
    if not isinstance(cert["certified"], bool):
        raise f.bad("certificate.certified", cert["certified"], "true or false")
    if not isinstance(cert.get("failed"), list) or not all(isinstance(x, str) for x in cert["failed"]):
        raise f.bad("certificate.failed", cert.get("failed"), "a list of check names")
    if not isinstance(cert.get("checks"), dict):
        raise f.bad("certificate.checks", cert.get("checks"), "an object")
    car = FullCar(vehicle)
    model = car.design(spec.road_filter_rad_s) if n == 18 else car.minimal
    r = Realization(model.name, mats["A"], mats["B_u"], mats["B_w"], tuple(states), tuple(disturbance),
                    mats["C_accel"], mats["D_accel"], mats["C_deflection"], model.C_tyre, model.D_tyre_w)
    design = Design(gains, gamma, P, r, spec, rho, data["status"], data["solver"], solve_time, scaling,
                    iterations=data["iterations"], rule_gammas=rule_gammas, gamma_joint=gamma_joint)
    return design, vehicle


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, bool) or isinstance(b, bool):
        return a is b
    return abs(a - b) <= MATCH_RTOL * max(abs(a), abs(b))


def check_design_vehicle(design: Design, vehicle: VehicleParams, recorded: VehicleParams | None = None,
                         where: str = "design") -> None:
    """Refuse a design whose plant is not ``vehicle``'s.

    Compares the vehicle the design ``recorded`` (field by field, all but
    :data:`SIMULATION_ONLY_FIELDS`, relative tolerance :data:`MATCH_RTOL`), then the design's
    realization (A, B_u, B_w, C_accel, D_accel, C_deflection and the state names) with
    ``vehicle``'s own model, entry by entry within :data:`MATCH_RTOL` of each matrix's largest entry:
    the first catches a design for another car, the second a matrix edited by hand.

    Raises
    ------
    DesignFileError
        Naming the first field or matrix entry that differs, and both values.
    """
    if recorded is not None:
        diff = [x.name for x in fields(VehicleParams) if x.name not in SIMULATION_ONLY_FIELDS
                and not _same(getattr(recorded, x.name), getattr(vehicle, x.name))]
        if diff:
            k = diff[0]
            more = f" (and {len(diff) - 1} more: {', '.join(diff[1:])})" if len(diff) > 1 else ""
            raise DesignFileError(
                f"{where}: made for a vehicle with vehicle.{k} = {getattr(recorded, k)!r}, this run has"
                f" {getattr(vehicle, k)!r}{more}; make a design for this vehicle (suspension design --config)")
    r = design.realization
    car = FullCar(vehicle)
    model = car.design(design.spec.road_filter_rad_s) if r.n_states == 18 else car.minimal
    if tuple(r.states) != tuple(model.states):
        raise DesignFileError(f"{where}: states = {_short(list(r.states))}: must be this vehicle's"
                              f" {model.n_states} design states {_short(list(model.states))}")
    for name in _MATRICES:
        got, want = getattr(r, name), getattr(model, name)
        scale = max(float(np.abs(want).max()), np.finfo(float).tiny)
        err = np.abs(got - want)
        if err.max() > MATCH_RTOL * scale:
            idx = tuple(int(i) for i in np.unravel_index(np.argmax(err), err.shape))
            raise DesignFileError(
                f"{where}: {name}{list(idx)} = {got[idx]!r}: must be this vehicle's {want[idx]!r} (within"
                f" {MATCH_RTOL:g} of the matrix's largest entry, {scale:.4g}); the matrices are not this"
                " vehicle's (edited, or made for another model)")


def _failed_checks(cert: dict[str, Any]) -> str:
    parts = []
    for k in cert["failed"]:
        chk = cert["checks"][k]
        fig = chk.get("figure")
        parts.append(f"{k} (figure {fig:.4g}{', ' + chk['where'] if chk.get('where') else ''})"
                     if isinstance(fig, float) else k)
    return "; ".join(parts)


def load_design(path: str | Path, vehicle: VehicleParams | None = None) -> dict[str, Any]:
    """Read a design file, check it against ``vehicle`` and re-run its certificate.

    Every field's type and shape is checked; the :class:`Design` is rebuilt from the file (spec
    from ``preset`` through :meth:`HinfSpec.from_dict`, realization from the stored matrices);
    :func:`check_design_vehicle` compares it with ``vehicle`` (default: the paper's Table 2 car);
    :func:`certify` is run on it again. The stored certificate is never trusted: the recomputed
    one decides, and a file whose stored verdict disagrees with it is refused as well.

    Parameters
    ----------
    path : str or Path
        A JSON file written by :func:`save_design` (``suspension design``).
    vehicle : VehicleParams, optional
        The vehicle the design will control.

    Returns
    -------
    dict
        The file's fields, with ``gains`` (R, 4, n) and ``rules`` (R, 4) as arrays,
        ``certificate`` the recomputed certificate (the file's is ``stored_certificate``),
        ``design`` the rebuilt :class:`Design`, ``sha256`` the hash of the file's bytes and ``path``.

    Raises
    ------
    DesignFileError
        The file is unreadable, not UTF-8 JSON, has a missing, unknown or malformed field, is
        for another vehicle or model, or contradicts its recomputed certificate.
    NotCertifiedError
        The recomputed certificate fails.
    """
    path = Path(path)
    f = _File(str(path))
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise f.error(f"cannot be read ({exc.strerror})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise f.error(f"not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start}); must be the"
                      " JSON that 'suspension design' writes") from None
    try:
        data = json.loads(text, parse_constant=_no_constant)
    except json.JSONDecodeError as exc:
        raise f.error(f"not valid JSON ({exc.msg}, line {exc.lineno})") from None
    except ValueError as exc:  # NaN, Infinity: not JSON numbers
        raise f.error(f"not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise f.error(f"must hold a JSON object, not {type(data).__name__}")
    design, recorded = _read_design(data, f.where)
    check_design_vehicle(design, vehicle or VehicleParams(), recorded, where=f"design file {f.where!r}")
    cert = certify(design)
    design.certificate = cert
    if not cert["certified"]:
        raise NotCertifiedError(f"design file {f.where!r}: the certificate re-run on load fails:"
                                f" {_failed_checks(cert)}; an uncertified design is never used")
    if data["certificate"]["certified"] is not True:
        raise f.error("certificate.certified = False, but the certificate re-run on load passes: the file"
                      " contradicts itself; write it again with 'suspension design'")
    out = dict(data)
    out.update(gains=design.gains, rules=np.array(design.spec.rules, dtype=float), certificate=cert,
               stored_certificate=data["certificate"], design=design,
               sha256=hashlib.sha256(raw).hexdigest(), path=f.where)
    return out


def cache_dir() -> Path:
    """Where computed designs are cached: ``$SUSPENSION_CACHE`` or ``~/.cache/suspension``."""
    import os

    return Path(os.environ.get("SUSPENSION_CACHE", Path.home() / ".cache" / "suspension"))


def cached_design(vehicle: VehicleParams, spec: HinfSpec,
                  on_solve: Callable[[HinfSpec], None] | None = None) -> dict[str, Any]:
    """The design for (vehicle, spec) from the cache, computed and stored once.

    Loaded with :func:`load_design` like any file, so checked against ``vehicle`` and
    re-certified on every call. A cache entry that fails those checks (edited, truncated, written
    by another version) is never used: it is solved again and replaced.
    """
    path = cache_dir() / f"design-{spec.name}-{spec_hash(vehicle, spec)}.json"
    if path.exists():
        try:
            return load_design(path, vehicle)
        except DesignError:
            pass  # recomputed below; the fresh file is loaded and checked the same way
    if on_solve is not None:
        on_solve(spec)
    design = synthesize(vehicle, spec)
    if not design.certified:
        raise NotCertifiedError(f"the {spec.name} design is not certified (failed:"
                                f" {_failed_checks(design.certificate)}); it is not used")
    save_design(design, vehicle, path)
    return load_design(path, vehicle)
