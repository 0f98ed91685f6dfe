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
``gamma`` requires (docs/assumptions.md). The paper's 16-state corner form is not stabilizable and is refused.

Numerics: states are balanced by the disturbance Gramian of the passive car, forces are in kN,
every LMI is imposed with ``<= -2 margin I`` and the certificate checks ``<= -margin I``, so the
strictness survives the solver's tolerance.

Two-gain form (``rule_form = "two-gain"``, the ``clearance`` preset): stage 1 and 2 on the single
comfort rule give the comfort gain; the clearance gain adds a strut spring and damper
(:func:`clearance_gain`); rule j takes corner i's row from the comfort gain where ``lambda_i = 1``
and from the clearance gain where ``lambda_i = 0`` (:func:`two_gain_rules`); then, the gains fixed,
:func:`blend_lyapunov` finds one Q for all 16 rules' LMIs: (26) with the comfort rule's acceleration
rows and, for every other rule, without rows (stability under saturation and the dissipation level),
(27) and (28) for every corner. The blend is then certified as it occurs.

This module: stage 1 (joint, common Q), stage 2 (per-rule gains), per-rule Q, the two-gain form,
bisection on rho, :func:`synthesize`.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from suspension.design.certificate import certify
from suspension.design.lmis import Scaled, acceleration_corners, hinf_lmi, performance_rows, region_lmi, scale
from suspension.design.record import Design
from suspension.design.spec import RATTLE_SLACK, SOLVER_TOL, HinfSpec
from suspension.exceptions import DesignError
from suspension.model.fuzzy import check_membership_for
from suspension.model.params import VehicleParams
from suspension.model.plant import FullCar, Realization, pbh_uncontrollable_modes
from suspension.validation import check_type

__all__ = ["synthesize", "cvx_solve", "stage1", "stage2", "per_rule", "bisect_rho", "clearance_gain",
           "two_gain_rules", "blend_lyapunov", "SOLVED", "REGION_SLACK",
           "BLEND_SCALE"]

#: Stage 1 imposes the pole region on a disk this fraction smaller: with Q then fixed, stage 2's
#: feasible set has an interior around stage 1's gain (on the edge the solver reports inaccurate).
REGION_SLACK = 1e-3
#: :func:`blend_lyapunov` scales the disturbance this many times more than the design problems.
BLEND_SCALE = 100.0

# --------------------------------------------------------------------------------- solve
def cvx_solve(prob, spec: HinfSpec) -> tuple[str, float]:
    """Solve a cvxpy problem with the spec's solver (Clarabel, falling back to SCS when allowed).

    Parameters
    ----------
    prob : cvxpy.Problem
        The problem; its variables hold the solution afterwards.
    spec : HinfSpec
        ``solver`` and ``fallback`` choose the solvers tried, in order.

    Returns
    -------
    (str, float)
        The solver status (``"optimal"``, ``"optimal (SCS)"``, ``"infeasible"``,
        ``"solver_error (...)"``, ...) and the wall time (s). Nothing is raised for a failed
        solve: the caller reads the status (see :data:`SOLVED`).

    Examples
    --------
    >>> import cvxpy as cp
    >>> from suspension.design import HinfSpec
    >>> x = cp.Variable()
    >>> status, wall = cvx_solve(cp.Problem(cp.Minimize(x), [x >= 2]), HinfSpec())
    >>> status in SOLVED, round(float(x.value), 4)
    (True, 2.0)
    """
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


SOLVED = ("optimal", "optimal (SCS)")


def stage1(sc: Scaled, spec: HinfSpec, rules: np.ndarray, rho: float, *, hinf: bool = True,
            rattle: bool = True, force: bool = True, free: str | None = None,
            fixed_t: float | None = None):
    """The joint common-Q problem reduced to one gain: every corner row that any rule weights,
    every corner's rattle bound, every force bound (see module docs: this has the same optimal
    gamma as the 16-rule problem). ``free`` = 'delta' or 'sigma' minimizes that bound instead;
    ``fixed_t`` makes it a feasibility problem at that level of gamma^2/(4 t0).

    Parameters
    ----------
    sc : Scaled
    spec : HinfSpec
    rules : ndarray (R, 4)
    rho : float
    hinf, rattle, force : bool
        Which LMI families to impose (diagnosis drops them in turn).
    free : {"delta", "sigma"}, optional
    fixed_t : float, optional

    Returns
    -------
    (dict or None, str, float)
        ``Q``, ``Y``, ``t``, ``bound`` (None when not solved), the status and the wall time (s).

    Examples
    --------
    >>> import numpy as np
    >>> from suspension.design import preset_spec
    >>> from suspension.design.lmis import scale
    >>> from suspension.model.params import VehicleParams
    >>> from suspension.model.plant import FullCar
    >>> spec = preset_spec("paper")
    >>> sc = scale(FullCar(VehicleParams()).design(spec.road_filter_rad_s))
    >>> one = np.array([[1.0, 1.0, 1.0, 1.0]])  # the single rule of "hinf": a small problem
    >>> sol, status, wall = stage1(sc, spec, one, spec.rho)
    >>> status, sol["Q"].shape, bool(sol["t"] > 0)
    ('optimal', (18, 18), True)
    """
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
        cons.append(hinf_lmi(cp, sc, spec, AQ, Q, Y, t, psiQ) << -m2 * np.eye(n + 9))
    if spec.max_pole_radps is not None and spec.impose_pole_region:  # the pole region (Chilali & Gahinet)
        # a disk REGION_SLACK smaller than stage 2's, so stage 2 (Q fixed) finds Y1 inside, not on its edge
        r = spec.max_pole_radps * (1 - REGION_SLACK)
        cons.append(region_lmi(cp, sc, AQ, Q, Y, r) << -m2 * np.eye(2 * n))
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
    status, wall = cvx_solve(prob, spec)
    if status not in SOLVED:
        return None, status, wall
    tval = fixed_t if fixed_t is not None else (float(t.value) if t.value is not None else None)
    return {"Q": Q.value, "Y": Y.value, "t": tval,
            "bound": float(bound.value) if free else None}, status, wall


def stage2(sc: Scaled, spec: HinfSpec, rules: np.ndarray, rho: float, Q: np.ndarray,
            Y1: np.ndarray, t1: float):
    """Per-rule gains with the common Q fixed: rule j minimizes its own bound t_j over its
    acceleration rows. Always feasible: the joint gain ``Y1`` satisfies every rule's LMIs.

    The rules are independent problems; they are solved on one thread per core (Clarabel releases
    the GIL), each thread with its own cvxpy problem, so the result does not depend on scheduling.

    Parameters
    ----------
    sc : Scaled
    spec : HinfSpec
    rules : ndarray (R, 4)
    rho : float
    Q, Y1 : ndarray
        Stage 1's common Q and gain.
    t1 : float
        Stage 1's level.

    Returns
    -------
    ((list, ndarray) or None, list of str, float)
        Per-rule Y and t (None on failure), the statuses and the wall time (s).

    Examples
    --------
    Stage 1 then stage 2 take a few seconds, so this one is not run with the tests:

    >>> import numpy as np
    >>> from suspension.design import preset_spec
    >>> from suspension.design.lmis import scale
    >>> from suspension.model.params import VehicleParams
    >>> from suspension.model.plant import FullCar
    >>> spec = preset_spec("paper")
    >>> sc = scale(FullCar(VehicleParams()).design(spec.road_filter_rad_s))
    >>> one = np.array([[1.0, 1.0, 1.0, 1.0]])  # the single rule of "hinf": a small problem
    >>> sol, _, _ = stage1(sc, spec, one, spec.rho)  # doctest: +SKIP
    >>> (Ys, ts), statuses, _ = stage2(sc, spec, one, spec.rho, sol["Q"], sol["Y"], sol["t"])  # doctest: +SKIP
    >>> statuses, bool(ts[0] <= sol["t"] * (1 + 1e-6))  # doctest: +SKIP
    (['optimal'], True)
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
            cons.append(hinf_lmi(cp, sc, spec, AQ, Q, Y, t, psiQ) << -m2 * np.eye(n + 9))
        for i in range(4):  # (28) with Q fixed is a second-order cone
            cons.append(cp.norm(k * Y[i, :] @ Qinv_half) <= np.sqrt(1 - 2 * m2))
        if spec.max_pole_radps is not None and spec.impose_pole_region:  # stage 1's Y1 satisfies it
            # congruence by diag(Q^-1/2, Q^-1/2) (Q is fixed): the same inertia, and a margin free of
            # Q's scale, |Q^-1/2 (A + B K) Q^1/2| < r, as the certificate checks it
            Mn = Qinv_half @ (AQ + sc.B @ Y) @ Qinv_half
            r = spec.max_pole_radps
            cons.append(cp.bmat([[-r * np.eye(n), Mn], [Mn.T, -r * np.eye(n)]]) << -m2 * np.eye(2 * n))
        prob = cp.Problem(cp.Minimize(t), cons)
        out = []
        for j in indices:
            c, d = performance_rows(sc, spec, rules[j])
            rcQ.value, rd.value = c @ Q, d
            status, dt = cvx_solve(prob, spec)
            ok = status in SOLVED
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


def per_rule(sc: Scaled, spec: HinfSpec, rules: np.ndarray, rho: float):
    """The paper's own form: each rule its own Q_j, Y_j, t_j (blends then not certified).

    Parameters
    ----------
    sc : Scaled
    spec : HinfSpec
    rules : ndarray (R, 4)
    rho : float

    Returns
    -------
    ((Q, Y, t) or None, list of str, float)
        Per-rule arrays (None at the first failure), the statuses and the wall time (s).

    Examples
    --------
    One rule takes about 3 s, so this one is not run with the tests:

    >>> import numpy as np
    >>> from suspension.design import preset_spec
    >>> from suspension.design.lmis import scale
    >>> from suspension.model.params import VehicleParams
    >>> from suspension.model.plant import FullCar
    >>> spec = preset_spec("paper")
    >>> sc = scale(FullCar(VehicleParams()).design(spec.road_filter_rad_s))
    >>> one = np.array([[1.0, 1.0, 1.0, 1.0]])  # the single rule of "hinf": a small problem
    >>> (Qs, Ys, ts), statuses, _ = per_rule(sc, spec, one, spec.rho)  # doctest: +SKIP
    >>> statuses, Qs.shape  # doctest: +SKIP
    (['optimal'], (1, 18, 18))
    """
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
        cons.append(hinf_lmi(cp, sc, spec, AQ, Q, Y, t, psiQ) << -m2 * np.eye(n + 9))
        a = on[i] * (np.sqrt(rho) / spec.delta_m * (sc.C_defl[i:i + 1] @ Q))
        cons.append(cp.bmat([[-np.eye(1), a], [a.T, -Q]]) << -m2 * np.eye(n + 1))
    if spec.max_pole_radps is not None and spec.impose_pole_region:
        cons.append(region_lmi(cp, sc, AQ, Q, Y, spec.max_pole_radps) << -m2 * np.eye(2 * n))
    Z = cp.Variable((4, 4), symmetric=True)
    k = np.sqrt(rho) / (spec.sigma_n / sc.su)
    cons += [cp.bmat([[Z, k * Y], [k * Y.T, Q]]) >> 0, cp.diag(Z) <= 1 - m2]
    prob = cp.Problem(cp.Minimize(t), cons)
    Qs, Ys, ts, statuses, wall = [], [], [], [], 0.0
    for lam in rules:
        c, d = performance_rows(sc, spec, lam)
        rc.value, rd.value, on.value = c, d, (lam == 0).astype(float)
        status, dt = cvx_solve(prob, spec)
        wall += dt
        statuses.append(status)
        if status not in SOLVED + ("optimal_inaccurate",):  # the certificate has the last word
            return None, statuses, wall
        Qs.append(Q.value.copy())
        Ys.append(Y.value.copy())
        ts.append(float(t.value))
    return (np.array(Qs), np.array(Ys), np.array(ts)), statuses, wall


def clearance_gain(r: Realization, spec: HinfSpec) -> np.ndarray:
    """The strut spring and damper the clearance rule adds, as a state feedback (SI).

    ``dK x = -(k d + c d')`` per corner, with ``d = C_deflection x`` and ``d' = C_deflection A x``
    (exact: the deflection reads positions only, whose derivatives are velocity states, so neither
    the force nor the disturbance enters it).

    Parameters
    ----------
    r : Realization
        The design realization.
    spec : HinfSpec
        ``clearance_stiffness_n_per_m`` (k) and ``clearance_damping_ns_per_m`` (c).

    Returns
    -------
    ndarray (4, n)
        N per unit of each state.

    Raises
    ------
    DesignError
        The realization's deflection reads an input (then its rate is not a state feedback).

    Examples
    --------
    >>> from suspension.design import preset_spec
    >>> from suspension.model.plant import FullCar
    >>> r = FullCar().design(0.69)
    >>> dK = clearance_gain(r, preset_spec("clearance"))
    >>> round(float(dK[0] @ r.C_deflection[0] / (r.C_deflection[0] @ r.C_deflection[0])), 6)  # -k along the deflection
    -64000.0
    """
    Cd = r.C_deflection
    rate = Cd @ r.A
    if np.abs(Cd @ r.B_u).max() > 0 or np.abs(Cd @ r.B_w).max() > 0:
        raise DesignError(f"realization {r.name!r}: the deflection reads an input; the clearance damper"
                          " needs a deflection whose rate is a state")
    return -(spec.clearance_stiffness_n_per_m * Cd + spec.clearance_damping_ns_per_m * rate)


def two_gain_rules(comfort: np.ndarray, clearance: np.ndarray, rules: np.ndarray) -> np.ndarray:
    """Each rule's gain: corner i's row from ``comfort`` where ``lambda_i = 1``, else from ``clearance``.

    Parameters
    ----------
    comfort, clearance : ndarray (4, n)
    rules : ndarray (R, 4)

    Returns
    -------
    ndarray (R, 4, n)

    Examples
    --------
    >>> import numpy as np
    >>> g = two_gain_rules(np.zeros((4, 2)), np.ones((4, 2)), np.array([[1, 0, 1, 0]]))
    >>> g[0, :, 0].tolist()
    [0.0, 1.0, 0.0, 1.0]
    """
    lam = np.asarray(rules, dtype=float)[:, :, None]
    return lam * comfort[None] + (1 - lam) * clearance[None]


def blend_lyapunov(sc: Scaled, spec: HinfSpec, rules: np.ndarray, gains: np.ndarray, rho: float):
    """One Q for every rule's LMIs (26)-(28), the gains given (scaled): an analysis problem.

    The rules with an acceleration row (:func:`~suspension.design.lmis.acceleration_corners`) share
    one level ``t_c``, the others one level ``t_b``; minimizes ``t_c + t_b``.

    Parameters
    ----------
    sc : Scaled
    spec : HinfSpec
    rules : ndarray (R, 4)
    gains : ndarray (R, 4, n)
        The rules' gains in the solver's units (``K_scaled = K_SI S / su``).
    rho : float

    Returns
    -------
    ((Q, ts) or None, str, float)
        The scaled Q and each rule's level (in ``sc``'s units: ``gamma_j^2 = 4 t_j sc.t0``), the
        status and the wall time (s).

    Examples
    --------
    Takes a few seconds, so this one is not run with the tests:

    >>> import numpy as np
    >>> from suspension.design import preset_spec
    >>> from suspension.design.lmis import scale
    >>> from suspension.model.plant import FullCar
    >>> spec = preset_spec("clearance")
    >>> sc = scale(FullCar().design(spec.road_filter_rad_s))
    >>> one = np.ones((1, 4))
    >>> sol, _, _ = stage1(sc, spec, one, spec.rho)  # doctest: +SKIP
    >>> K = sol["Y"] @ np.linalg.inv(sol["Q"])  # doctest: +SKIP
    >>> (Q, ts), status, _ = blend_lyapunov(sc, spec, one, K[None], spec.rho)  # doctest: +SKIP
    >>> status  # doctest: +SKIP
    'optimal'
    """
    import cvxpy as cp

    n = sc.A.shape[0]
    m2 = 2 * spec.margin
    # the blend dissipates far less than a designed rule (gamma^2 in the 10^4): the disturbance is
    # scaled BLEND_SCALE times more, so the levels stay near 1 where the solver's tolerance is small
    # against the margin; a congruence (w scaled by sqrt(BLEND_SCALE)) maps the LMI back with a margin
    # at least as large
    sc2 = replace(sc, E=sc.E / np.sqrt(BLEND_SCALE), t0=sc.t0 * BLEND_SCALE)
    Q = cp.Variable((n, n), symmetric=True)
    tc = cp.Variable(nonneg=True)
    tb = cp.Variable(nonneg=True)
    AQ = sc.A @ Q
    cons = [Q >> m2 * np.eye(n)]
    with_rows = []
    seen: set[tuple[bytes, bytes]] = set()
    for j, lam in enumerate(rules):
        acc_on = acceleration_corners(spec, lam)
        acc = np.flatnonzero(acc_on)
        with_rows.append(len(acc) > 0)
        key = (np.ascontiguousarray(gains[j]).tobytes(), acc_on.tobytes())
        if key in seen:  # a rule with the gain and rows of one already posed adds no constraint
            continue
        seen.add(key)
        Y = gains[j] @ Q
        for i in acc if len(acc) else [None]:
            psiQ = (sc.C_acc[i:i + 1] @ Q + sc.D_acc[i:i + 1] @ Y) if i is not None else np.zeros((1, n))
            cons.append(hinf_lmi(cp, sc2, spec, AQ, Q, Y, tc if len(acc) else tb, psiQ) << -m2 * np.eye(n + 9))
    return _solve_blend(cp, sc, spec, Q, tc, tb, cons, gains, rho, with_rows)


def _solve_blend(cp, sc: Scaled, spec: HinfSpec, Q, tc, tb, cons: list, gains: np.ndarray, rho: float,
                 with_rows: list[bool]):
    """The blend problems' common end: (27) per corner in its Schur form (as in stage 1) and (28) once
    per distinct gain row, then minimize the levels and solve; ``((Q, ts) or None, status, wall)``."""
    n = sc.A.shape[0]
    m2 = 2 * spec.margin
    for i in range(4):
        cons.append(rho * (sc.C_defl[i:i + 1] @ Q @ sc.C_defl[i:i + 1].T) <= (1 - RATTLE_SLACK) * spec.delta_m ** 2)
    k = np.sqrt(rho) / (spec.sigma_n / sc.su)
    rows = np.unique(np.round(gains.reshape(-1, n), 12), axis=0)
    Z = cp.Variable(len(rows), nonneg=True)
    for q, row in enumerate(rows):
        a = k * (row[None] @ Q)
        cons.append(cp.bmat([[cp.reshape(Z[q], (1, 1), order="C"), a], [a.T, Q]]) >> 0)
    cons.append(Z <= 1 - m2)
    objective = tc + tb if any(with_rows) and not all(with_rows) else (tc if all(with_rows) else tb)
    status, wall = cvx_solve(cp.Problem(cp.Minimize(objective), cons), spec)
    if status not in SOLVED:
        return None, status, wall
    ts = BLEND_SCALE * np.array([float(tc.value) if w else float(tb.value) for w in with_rows])
    return (Q.value, ts), status, wall


def blend_lyapunov_polytopic(sc: Scaled, spec: HinfSpec, rules: np.ndarray, gains: np.ndarray, rho: float):
    """One Q for every rule at every vertex of the saturation sector, the gains given: the analysis
    problem of a design whose gains were not made by the LMIs (``comfort_synthesis = "h2"``).

    For each distinct rule gain and each vertex of :func:`~suspension.design.lmis.sector_vertices`,
    :func:`~suspension.design.lmis.polytopic_lmi` (the comfort rule with its four acceleration rows
    at level ``t_c``, the others without at ``t_b``), then (27) for every corner and (28) for every
    distinct gain row, as :func:`blend_lyapunov`; minimizes ``t_c + t_b``. The disturbance is scaled
    as there (``BLEND_SCALE``).

    Parameters
    ----------
    sc : Scaled
    spec : HinfSpec
    rules : ndarray (R, 4)
    gains : ndarray (R, 4, n)
        The rules' gains in the solver's units.
    rho : float

    Returns
    -------
    ((Q, ts) or None, str, float)
        As :func:`blend_lyapunov`.
    """
    import cvxpy as cp

    from suspension.design.lmis import polytopic_lmi, sector_vertices

    n = sc.A.shape[0]
    m2 = 2 * spec.margin
    sc2 = replace(sc, E=sc.E / np.sqrt(BLEND_SCALE), t0=sc.t0 * BLEND_SCALE)
    Q = cp.Variable((n, n), symmetric=True)
    tc = cp.Variable(nonneg=True)
    tb = cp.Variable(nonneg=True)
    AQ = sc.A @ Q
    cons = [Q >> m2 * np.eye(n)]
    # no acceleration rows: with the gains given, one Q over 16 sector vertices and a performance
    # row is beyond Clarabel's accuracy; the comfort rule's H-inf bound is certified on its own
    # (comfort_bound), as the two-gain form's is
    with_rows = [False] * len(rules)
    seen: set[bytes] = set()
    for j in range(len(rules)):
        key = np.ascontiguousarray(gains[j]).tobytes()
        if key in seen:
            continue
        seen.add(key)
        Y = gains[j] @ Q
        for theta in sector_vertices(spec.epsilon):
            L = polytopic_lmi(cp, sc2, AQ, Q, Y, theta, tc if with_rows[j] else tb, with_rows[j])
            cons.append(L << -m2 * np.eye(L.shape[0]))
    return _solve_blend(cp, sc, spec, Q, tc, tb, cons, gains, rho, with_rows)


def comfort_bound(sc: Scaled, spec: HinfSpec, gain: np.ndarray) -> tuple[float | None, str, float]:
    """The comfort rule's own H-inf bound: the smallest ``t`` (``gamma^2 / (4 t0)``) of the bounded-real
    LMI of :func:`~suspension.design.lmis.polytopic_lmi` with its four acceleration rows, unsaturated,
    with a Lyapunov matrix of its own.

    Parameters
    ----------
    sc : Scaled
    spec : HinfSpec
    gain : ndarray (4, n)
        The comfort gain in the solver's units.

    Returns
    -------
    (float or None, str, float)
        ``t``, the status and the wall time (s).
    """
    import cvxpy as cp

    from suspension.design.lmis import polytopic_lmi

    n = sc.A.shape[0]
    m2 = 2 * spec.margin
    Q = cp.Variable((n, n), symmetric=True)
    t = cp.Variable(nonneg=True)
    L = polytopic_lmi(cp, sc, sc.A @ Q, Q, gain @ Q, np.ones(4), t, True)
    prob = cp.Problem(cp.Minimize(t), [Q >> m2 * np.eye(n), L << -m2 * np.eye(L.shape[0])])
    status, wall = cvx_solve(prob, spec)
    # an inaccurate optimum is still a candidate bound: the certificate checks it independently
    # (Hamiltonian bisection, comfort_rule_within_own_bound), so it is used, never trusted
    usable = status in SOLVED or (status.startswith("optimal_inaccurate") and t.value is not None)
    return (float(t.value) if usable else None), status, wall


def bisect_rho(sc: Scaled, spec: HinfSpec, rules: np.ndarray, vehicle: VehicleParams,
                r: Realization, iterations: list, rel_tol: float = 0.005, force: bool = True):
    """Smallest gamma^2 (to ``rel_tol``) whose LMIs are feasible with rho = gamma^2/4 * energy.

    Then V(x(t)) <= gamma^2/4 * integral |w|^2 <= rho on every road of that energy (eq. 38), so the
    rattle and force bounds hold there. Each step is a feasibility problem at fixed gamma^2.

    Parameters
    ----------
    sc : Scaled
    spec : HinfSpec
    rules : ndarray (R, 4)
    vehicle : VehicleParams
    r : Realization
    iterations : list
        Each step's record is appended (it goes into the design file).
    rel_tol : float
    force : bool
        Impose the force bound (28).

    Returns
    -------
    (float, dict, float)
        rho, stage 1's solution there and the total solver time (s).

    Raises
    ------
    DesignError
        No gamma is feasible (with a diagnosis).

    Examples
    --------
    A bisection solves a dozen problems (tens of seconds), so this one is not run with the tests:

    >>> import numpy as np
    >>> from suspension.design import preset_spec
    >>> from suspension.design.lmis import scale
    >>> from suspension.model.params import VehicleParams
    >>> from suspension.model.plant import FullCar
    >>> spec = preset_spec("paper")
    >>> sc = scale(FullCar(VehicleParams()).design(spec.road_filter_rad_s))
    >>> one = np.array([[1.0, 1.0, 1.0, 1.0]])  # the single rule of "hinf": a small problem
    >>> spec = preset_spec("physical")
    >>> r = FullCar(VehicleParams()).design(spec.road_filter_rad_s)
    >>> rho, sol, total = bisect_rho(scale(r), spec, one, VehicleParams(), r, [])  # doctest: +SKIP
    >>> bool(rho > 0), sorted(sol)  # doctest: +SKIP
    (True, ['Q', 'Y', 'bound', 't'])
    """
    from suspension.design.diagnosis import diagnose  # diagnose builds on stage1: imported here, not at the top

    total = 0.0

    def feasible(g2: float):
        nonlocal total
        rho = g2 / 4 * spec.road_energy
        sol, status, wall = stage1(sc, spec, rules, rho, fixed_t=g2 / (4 * sc.t0), force=force)
        total += wall
        iterations.append({"gamma_squared": g2, "rho": rho, "feasible": sol is not None, "status": status})
        return sol, rho

    base, status, wall = stage1(sc, spec, rules, 1e-12)  # no rattle/force: a lower bound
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
                rho_r, _, _ = bisect_rho(sc, spec, rules, vehicle, r, [], rel_tol=0.05, force=False)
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


def rule_gains(comfort: np.ndarray, clearance: np.ndarray, rules: np.ndarray, rule_form: str) -> np.ndarray:
    """Each rule's gain (R, 4, n) from a comfort and a clearance gain, by ``rule_form``.

    ``two-gain``: corner i's row from the comfort gain where ``lambda_i = 1`` (:func:`two_gain_rules`);
    ``whole-car``: the comfort gain for the rule whose every corner is comfortable, the clearance gain
    for every other rule; one rule: the comfort gain.

    Parameters
    ----------
    comfort, clearance : ndarray (4, n)
    rules : ndarray (R, 4)
    rule_form : str

    Returns
    -------
    ndarray (R, 4, n)

    Examples
    --------
    >>> import numpy as np
    >>> g = rule_gains(np.zeros((4, 2)), np.ones((4, 2)), np.array([[1, 1, 1, 1], [1, 0, 1, 1]]), "whole-car")
    >>> g[:, 0, 0].tolist()
    [0.0, 1.0]
    """
    rules = np.asarray(rules, dtype=float)
    if rule_form == "two-gain":
        return two_gain_rules(comfort, clearance, rules)
    comfortable = np.all(rules == 1, axis=1)[:, None, None]
    return np.where(comfortable, comfort[None], clearance[None])


def h2_gains(vehicle: VehicleParams, spec: HinfSpec, rules: np.ndarray,
             newton: bool = True) -> tuple[np.ndarray, dict]:
    """The rules' gains (R, 4, 18) in SI by the structured H2 synthesis on ISO roads (:mod:`suspension.design.h2`).

    The comfort gain with the spec's tyre-load and travel bounds; with more than one rule the
    clearance gain with its own bounds (``clearance_synthesis = "h2"``, from the passive car as the
    comfort gain: a start from the comfort gain took a third more steps) or the comfort gain plus
    the strut (``"strut"``). Neither feeds back the road
    height (the design state's last four entries are zero).

    Parameters
    ----------
    vehicle : VehicleParams
    spec : HinfSpec
    rules : ndarray (R, 4)
    newton : bool
        Start each descent with Newton steps (:data:`~suspension.design.h2.NEWTON_ITERATIONS`); False:
        quasi-Newton alone, as :func:`synthesize` retries when the first pair's blend is not certified.

    Returns
    -------
    (ndarray, dict)
        The gains and ``{"cpu_s", "record"}``: the record (for the design file) holds each gain's
        bounds and its ratios to the passive car per design speed.

    Raises
    ------
    DesignError
        A bound that no gain meets.
    """
    from suspension.design import h2

    if spec.actuator is None:
        raise DesignError("comfort_synthesis = 'h2' needs spec.actuator: the force scale is its force limit")
    t = time.process_time()
    from suspension.design.cascade import inner_bandwidth_radps

    # the inner loop's bandwidth with the datasheet valve lag: the design model's actuator
    lag = inner_bandwidth_radps(spec.actuator, spec.arc, spec.actuator.datasheet_valve_time_constant_s)
    common = {"force_scale_n": spec.actuator.force_limit_n, "accel_weight": spec.accel_weight,
              "force_weight": spec.force_weight, "max_pole_radps": spec.max_pole_radps,
              "min_decay_per_s": h2.MIN_DECAY_FRACTION * h2.slowest_decay_per_s(vehicle),
              "lag_radps": float(lag) if np.isfinite(lag) else None,
              "newton_iterations": h2.NEWTON_ITERATIONS if newton else 0}
    # a blend of two gains whose poles are in the disk may leave it: both gains are made again with a
    # smaller disk until every blend (a one-parameter family in the whole-car form) is inside
    disk = spec.max_pole_radps
    child_cpu = 0.0
    for shrink in (1.0, 0.93, 0.86):
        kw = {**common, "max_pole_radps": None if disk is None else disk * shrink}
        two = len(rules) > 1 and spec.clearance_synthesis == "h2"
        clearance_kw = {"tyre_load_ratio": spec.clearance_tyre_load_ratio,
                        "travel_ratio": spec.clearance_travel_ratio, "speeds_mps": h2.CLEARANCE_SPEEDS_MPS, **kw}
        # the two descents are independent (both from the passive car): the clearance gain's runs in a
        # forked process on the other core meanwhile, with the same numbers (the serial path where it cannot)
        pending = _Concurrent(h2.comfort_gain, vehicle, **clearance_kw) if two else None
        try:
            comfort, ci = h2.comfort_gain(vehicle, tyre_load_ratio=spec.tyre_load_ratio,
                                          travel_ratio=spec.travel_ratio, **kw)
        except DesignError as exc:
            if pending is not None:
                pending.cancel()
            raise DesignError(f"comfort rule: {exc}; a larger design.tyre_load_ratio or design.travel_ratio, or a"
                              " smaller design.accel_weight, relaxes it") from None
        except BaseException:
            if pending is not None:
                pending.cancel()
            raise
        record = {"method": "structured H2 on ISO 8608 roads (design.h2.comfort_gain)",
                  "speeds_mps": ci["speeds_mps"], "actuator_bandwidth_radps": common["lag_radps"],
                  "min_decay_per_s": common["min_decay_per_s"], "disk_radps": kw["max_pole_radps"],
                  "comfort": {"tyre_load_ratio": spec.tyre_load_ratio, "travel_ratio": spec.travel_ratio,
                              **_h2_summary(ci)}}
        if len(rules) == 1 or spec.clearance_synthesis != "h2":
            break
        try:
            # at the open-road speeds: the clearance gain holds the travel where a stop is approached at
            # speed; a 5 m/s bump is the comfort gain's (its travel bound there is what keeps the body
            # from floating), and 0.85 x passive travel at 5 m/s is more than a symmetric car's gains reach
            clearance, li = pending.result()
            if pending.forked:
                child_cpu += li["cpu_s"]
        except DesignError as exc:
            raise DesignError(f"clearance rule: {exc}; a larger design.clearance_travel_ratio or"
                              " design.clearance_tyre_load_ratio relaxes it") from None
        fastest, blend_re = _blend_poles(vehicle, comfort, clearance)
        if blend_re >= 0:
            # two good gains far apart can have unstable blends (then no common Lyapunov matrix
            # exists): the clearance gain again, from the comfort gain, finds the one nearest it
            clearance, li = h2.comfort_gain(vehicle, tyre_load_ratio=spec.clearance_tyre_load_ratio,
                                            travel_ratio=spec.clearance_travel_ratio,
                                            speeds_mps=h2.CLEARANCE_SPEEDS_MPS, K0=comfort, **kw)
            fastest, blend_re = _blend_poles(vehicle, comfort, clearance)
            if blend_re >= 0:
                raise DesignError(f"blends of the comfort and clearance gains are unstable (max Re {blend_re:.3g}/s):"
                                  " no Lyapunov matrix can certify them; a larger design.clearance_travel_ratio"
                                  " makes the two gains closer")
        record["clearance"] = {"tyre_load_ratio": spec.clearance_tyre_load_ratio,
                               "travel_ratio": spec.clearance_travel_ratio, "speeds_mps": li["speeds_mps"],
                               **_h2_summary(li)}
        record["blend_fastest_pole_radps"] = fastest
        if disk is None or fastest < (1 - 1e-3) * disk:
            break
    else:
        raise DesignError(f"blends of the comfort and clearance gains reach {fastest:.4g} rad/s, beyond the pole"
                          f" disk of {disk:.4g} rad/s, with both gains' disk down to 0.86 of it; a larger"
                          " design.max_pole_radps (a faster inner loop) relaxes it")
    if len(rules) > 1 and spec.clearance_synthesis != "h2":
        r = FullCar(vehicle).design(spec.road_filter_rad_s)
        clearance = comfort + clearance_gain(r, spec)
        record["clearance"] = {"strut_n_per_m": spec.clearance_stiffness_n_per_m,
                               "strut_ns_per_m": spec.clearance_damping_ns_per_m}
    elif len(rules) == 1:
        clearance = comfort
    gains = rule_gains(comfort, clearance, rules, spec.rule_form if len(rules) > 1 else "whole-car")
    return gains, {"cpu_s": time.process_time() - t + child_cpu, "record": record}


class _Concurrent:
    """``fn(*args, **kwargs)`` in a forked child process while the caller goes on; :meth:`result` returns
    its value or raises its :class:`DesignError`. Where no child can be forked (no ``fork`` start method,
    one core, a daemonic process) or the child dies, :meth:`result` calls ``fn`` here instead: the
    same numbers either way, the child being a copy of this process."""

    def __init__(self, fn, *args, **kwargs) -> None:
        import multiprocessing as mp
        import os

        self._call = (fn, args, kwargs)
        self._proc = self._conn = None
        self.forked = False
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
        if cores < 2 or "fork" not in mp.get_all_start_methods() or mp.current_process().daemon:
            return
        ctx = mp.get_context("fork")
        self._conn, child = ctx.Pipe(duplex=False)
        try:
            self._proc = ctx.Process(target=_run_in_child, args=(child, fn, args, kwargs), daemon=True)
            self._proc.start()
        except (OSError, AssertionError, ValueError):
            self._proc = None
        child.close()

    def result(self):
        if self._proc is not None:
            try:
                ok, value = self._conn.recv()
            except (EOFError, OSError):  # the child died: do it here
                ok, value = None, None
            finally:
                self._conn.close()
                self._proc.join()
                self._proc = None
            if ok is True:
                self.forked = True
                return value
            if ok is False:
                raise DesignError(value)
        fn, args, kwargs = self._call
        return fn(*args, **kwargs)

    def cancel(self) -> None:
        if self._proc is not None:
            self._proc.kill()
            self._proc.join()
            self._conn.close()
            self._proc = None


def _run_in_child(conn, fn, args, kwargs) -> None:
    try:
        out = (True, fn(*args, **kwargs))
    except DesignError as exc:
        out = (False, str(exc))
    except BaseException:  # noqa: BLE001 - anything else: the parent does it itself and sees it there
        out = (None, None)
    conn.send(out)
    conn.close()


def _blend_poles(vehicle: VehicleParams, comfort: np.ndarray, clearance: np.ndarray) -> tuple[float, float]:
    """The fastest pole (|s|, rad/s) and the largest real part (1/s) of ``lam comfort + (1 - lam)
    clearance`` over lam in [0, 1]."""
    m = FullCar(vehicle).minimal
    lam = np.linspace(0.0, 1.0, 201)[:, None, None]
    K = (lam * comfort[None, :, :14] + (1 - lam) * clearance[None, :, :14])
    ev = np.linalg.eigvals(m.A[None] + m.B_u[None] @ K)
    return float(np.abs(ev).max()), float(ev.real.max())


def _h2_summary(info: dict) -> dict:
    return {"ratios": {k: np.asarray(v).tolist() for k, v in info["ratios"].items()},
            "force_weight": info["force_weight"], "fastest_pole_radps": info["fastest_pole_radps"],
            "slowest_decay_per_s": info["slowest_decay_per_s"],
            "min_damping_ratio": info["min_damping_ratio"]}


def rho_max(sc: Scaled, spec: HinfSpec, Q: np.ndarray, gains: np.ndarray, slack: float = 0.99) -> float:
    """The largest invariant-set level whose rattle (27) and force (28) bounds the found Q still
    meets, times ``slack``: with the gains given, V = x'Px <= rho holds the deflection within
    ``delta_m`` and every force within ``sigma_n`` for every rho up to this.

    Parameters
    ----------
    sc : Scaled
    spec : HinfSpec
    Q : ndarray (n, n)
        The scaled Lyapunov matrix's inverse.
    gains : ndarray (R, 4, n)
        The scaled gains.
    slack : float

    Returns
    -------
    float
    """
    defl = np.einsum("ij,jk,ik->i", sc.C_defl, Q, sc.C_defl)
    r_defl = (1 - RATTLE_SLACK) * spec.delta_m ** 2 / defl.max()
    rows = gains.reshape(-1, gains.shape[-1])
    force = np.einsum("ij,jk,ik->i", rows, Q, rows) / (spec.sigma_n / sc.su) ** 2
    r_force = (1 - 2 * spec.margin) / force.max()
    return float(slack * min(r_defl, r_force))


def synthesize(vehicle: VehicleParams | None = None, spec: HinfSpec | None = None,
               realization: Realization | None = None) -> Design:
    """Solve the LMIs and certify the result (the ``info`` record is the returned Design).

    Common Q (default): stage 1 solves the joint problem for ``gamma`` and ``Q``; stage 2 gives
    each rule its gain. Per-rule Q: 16 independent problems. Raises :class:`DesignError` with a
    diagnosis when the LMIs are infeasible or the realization is not stabilizable.

    Parameters
    ----------
    vehicle : VehicleParams, optional
        The car (default: the paper's Table 2 car); it travels with the design.
    spec : HinfSpec, optional
        Default: the paper preset.
    realization : Realization, optional
        Default: the 18-state design realization of ``vehicle`` (:meth:`FullCar.design`).

    Returns
    -------
    Design
        Frozen, with its certificate (:func:`~suspension.design.certify`) and ``vehicle``.

    Raises
    ------
    ParameterError
        An argument of the wrong type (``ParameterTypeError``), or membership breakpoints beyond
        the vehicle's rattle limit (:func:`~suspension.model.fuzzy.check_membership_for`).
    DesignError
        Infeasible LMIs (with a diagnosis) or a realization that is not stabilizable.

    Examples
    --------
    >>> from suspension.design import preset_spec, synthesize
    >>> d = synthesize(spec=preset_spec("paper"))  # doctest: +SKIP
    >>> d.certified, round(d.gamma ** 2)  # doctest: +SKIP
    (True, ...)
    """
    from suspension.design.diagnosis import diagnose  # diagnose builds on stage1: imported here, not at the top

    vehicle = VehicleParams() if vehicle is None else check_type("vehicle", vehicle, VehicleParams)
    spec = HinfSpec() if spec is None else check_type("spec", spec, HinfSpec, "a suspension.design.HinfSpec"
                                                      " (preset_spec(name))")
    if realization is not None:
        check_type("realization", realization, Realization)
    check_membership_for(spec.membership, vehicle, f"spec {spec.name!r}: membership")
    r = realization or FullCar(vehicle).design(spec.road_filter_rad_s)
    bad = pbh_uncontrollable_modes(r.A, r.B_u)
    if bad:
        raise DesignError(f"realization {r.name!r} is not stabilizable: the PBH rank of [A - sI, B]"
                          f" drops at s = {', '.join(f'{b.real:.3g}' for b in bad)}; no gain moves"
                          f" these modes, so the strict LMIs have no solution")
    rules = np.array(spec.rules, dtype=float)
    sc = scale(r)
    iterations: list[dict[str, float]] = []
    total = 0.0
    gamma_joint = None
    if spec.rho is not None:
        rho = spec.rho
    else:
        rho, sol, total = bisect_rho(sc, spec, rules, vehicle, r, iterations)
    status = "optimal"
    h2_info = None
    if spec.comfort_synthesis == "h2":
        Ks_si, h2_info = h2_gains(vehicle, spec, rules)
        Ks = Ks_si @ sc.S / sc.su
        # the comfort rule's own bound does not depend on the blend: solved on a second thread beside it
        # (Clarabel releases the GIL), each its own cvxpy problem, so the numbers do not depend on timing
        from concurrent.futures import ThreadPoolExecutor

        beside = ThreadPoolExecutor(1)
        comfort_first = (Ks[0].copy(), beside.submit(comfort_bound, sc, spec, Ks[0].copy()))
        beside.shutdown(wait=False)
        got, status, wall = blend_lyapunov_polytopic(sc, spec, rules, Ks, rho)
        total += wall + h2_info["cpu_s"]
        if got is None and len(rules) > 1 and spec.clearance_synthesis == "h2":
            # the Newton-started descents may end at other local minima than quasi-Newton alone, whose
            # pair's blend the SDP can fail on (the SUV's and the van's of tests/test_balanced.py): the
            # gains again by quasi-Newton alone, and that pair certified instead
            try:
                again, info_again = h2_gains(vehicle, spec, rules, newton=False)
            except DesignError:
                again = None
            if again is not None:
                Ks_again = again @ sc.S / sc.su
                got_again, status_again, wall = blend_lyapunov_polytopic(sc, spec, rules, Ks_again, rho)
                total += wall + info_again["cpu_s"]
                if got_again is not None:
                    Ks_si, h2_info, Ks, got, status = again, info_again, Ks_again, got_again, status_again
                    h2_info["record"]["descent"] = "quasi-Newton alone (the Newton-started pair was not certified)"
        if got is None:
            what = "blend of the comfort and clearance gains" if len(rules) > 1 else "comfort gain"
            if "infeasible" in status:
                raise DesignError(f"no single Lyapunov matrix certifies the {what} (solver status {status!r}); a"
                                  " larger design.clearance_travel_ratio makes the two gains closer")
            # not a verdict on the LMIs: the solver stopped without one
            raise DesignError(f"the SDP solver failed on the certificate of the {what} (status {status!r}): a"
                              " solver failure, not infeasibility; design.solver = 'SCS' or design.fallback = true"
                              " tries another solver")
        Qc, ts = got
        rho = rho_max(sc, spec, Qc, Ks)
        if np.array_equal(Ks[0], comfort_first[0]):
            tcomf, status_c, wall = comfort_first[1].result()
        else:  # the gains were made again (the quasi-Newton retry): their own bound
            tcomf, status_c, wall = comfort_bound(sc, spec, Ks[0])
        total += wall
        if tcomf is None:
            raise DesignError(f"the comfort rule's H-inf bound: solver status {status_c!r}")
        # 0.1 % above the SDP's optimum: room for an inaccurate solve, checked by the certificate
        gamma_joint = float(np.sqrt(4 * tcomf * sc.t0) * (1 + (1e-6 if status_c in SOLVED else 1e-3)))
        Ys = np.array([K @ Qc for K in Ks])
        Qv = np.array([Qc])
    elif spec.rule_form == "two-gain":
        one = np.ones((1, 4))
        sol, status, wall = stage1(sc, spec, one, rho)
        total += wall
        if sol is None:
            raise DesignError(f"comfort rule: LMIs infeasible (solver status {status!r}). "
                              + diagnose(vehicle, spec, r, rho)["summary"])
        res, statuses, wall = stage2(sc, spec, one, rho, sol["Q"], sol["Y"], sol["t"])
        total += wall
        if res is None:
            raise DesignError(f"comfort rule's gain: solver status {statuses[-1]!r}")
        comfort = res[0][0] @ np.linalg.inv(sol["Q"])
        gamma_joint = float(np.sqrt(4 * res[1][0] * sc.t0))  # the comfort rule's own bound, its own Q
        clearance = comfort + clearance_gain(r, spec) @ sc.S / sc.su
        Ks = two_gain_rules(comfort, clearance, rules)
        got, status, wall = blend_lyapunov(sc, spec, rules, Ks, rho)
        total += wall
        if got is None:
            raise DesignError(f"no single Lyapunov matrix certifies the blend of the comfort and clearance"
                              f" gains (solver status {status!r}); a smaller clearance_stiffness_n_per_m or"
                              " clearance_damping_ns_per_m may be certifiable")
        Qc, ts = got
        Ys = np.array([K @ Qc for K in Ks])
        Qv = np.array([Qc])
    elif spec.common_lyapunov:
        if spec.rho is not None:
            sol, status, wall = stage1(sc, spec, rules, rho)
            total += wall
            if sol is None:
                raise DesignError(f"LMIs infeasible (solver status {status!r}). "
                                  + diagnose(vehicle, spec, r, rho)["summary"])
        gamma_joint = float(np.sqrt(4 * sol["t"] * sc.t0))
        Qc = sol["Q"]
        res, statuses, wall = stage2(sc, spec, rules, rho, Qc, sol["Y"], sol["t"])
        total += wall
        if res is None:
            raise DesignError(f"per-rule gains: solver status {statuses[-1]!r} at rule {len(statuses)}")
        Ys, ts = res
        Qv = np.array([Qc])
    else:
        res, statuses, wall = per_rule(sc, spec, rules, rho)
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
    if h2_info is not None:  # the gains as the synthesis made them, not round-tripped through Q
        gains_si = Ks_si
    uncertified = Design(gains_si, float(gammas.max()), P_si[0] if spec.common_lyapunov else P_si, r, spec,
                         rho, status, spec.solver, total, np.diag(S).copy(), vehicle, iterations=iterations,
                         rule_gammas=gammas, gamma_joint=gamma_joint,
                         **({"synthesis": h2_info["record"]} if h2_info is not None else {}))
    # the record handed out is made once its certificate is known; the uncertified one stays local
    return replace(uncertified, certificate=certify(uncertified))
