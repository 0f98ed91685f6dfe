"""Time the 16-rule T-S fuzzy H-infinity syntheses: the default design against the paper preset's.

Prints, in the same run: the default ``clearance`` design (comfort rule by stage 1 and 2 on one
rule, then one Lyapunov matrix for the 16-rule blend) with its certificate (target: <= 10 s on 2
cores); the paper preset's two-stage design (stage 1, stage 2 over 16 rules) with its certificate;
and the literal formulation as a baseline: all 192 LMIs of eq. (26)-(28) in one cvxpy problem with
the same scaling and solver. Each is the best of ``--repeat`` runs.

    .venv/bin/python benchmarks/synthesis.py [--repeat 3] [--no-baseline]
"""

from __future__ import annotations

import argparse
import platform
import time
import warnings

import numpy as np

warnings.filterwarnings("ignore")


def literal_192(spec, sc, rules, rho):
    """The paper's problem as written: common Q, per-rule Y_j, one gamma, every LMI at once."""
    import cvxpy as cp

    from suspension.design.lmis import force_lmi, hinf_lmi, rattle_lmi
    from suspension.design.solve import cvx_solve

    n = sc.A.shape[0]
    m2 = 2 * spec.margin
    Q = cp.Variable((n, n), symmetric=True)
    Ys = [cp.Variable((4, n)) for _ in rules]
    t = cp.Variable(nonneg=True)
    AQ = sc.A @ Q
    cons = [Q >> m2 * np.eye(n)]
    for j, lam in enumerate(rules):
        for i in range(4):
            psiQ = lam[i] * (sc.C_acc[i:i + 1] @ Q + sc.D_acc[i:i + 1] @ Ys[j])
            cons.append(hinf_lmi(cp, sc, spec, AQ, Q, Ys[j], t, psiQ) << -m2 * np.eye(n + 9))
            if lam[i] == 0:
                cons.append(rattle_lmi(cp, sc, spec, Q, i, rho) << -m2 * np.eye(n + 1))
            cons.append(force_lmi(cp, sc, spec, Q, Ys[j], i, rho) << -m2 * np.eye(n + 1))
    prob = cp.Problem(cp.Minimize(t), cons)
    t0 = time.perf_counter()
    status, _ = cvx_solve(prob, spec)
    wall = time.perf_counter() - t0
    g2 = 4 * float(t.value) * sc.t0 if t.value is not None else float("nan")
    return wall, status, g2, len(cons) - 1


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-baseline", action="store_true")
    args = ap.parse_args()

    import clarabel
    import cvxpy

    from suspension.design import preset_spec, synthesize
    from suspension.design.lmis import scale
    from suspension.design.solve import stage1, stage2
    from suspension.model.plant import FullCar

    print(f"machine: {platform.machine()}, {platform.processor() or 'cpu'}, python {platform.python_version()},"
          f" cvxpy {cvxpy.__version__}, clarabel {clarabel.__version__}")
    spec = preset_spec("paper")
    rules = np.array(spec.rules, dtype=float)
    sc = scale(FullCar().design(spec.road_filter_rad_s))
    walls = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        s1, st1, w1 = stage1(sc, spec, rules, spec.rho)
        s2, st2, w2 = stage2(sc, spec, rules, spec.rho, s1["Q"], s1["Y"], s1["t"])
        walls.append((time.perf_counter() - t0, w1, w2))
    t0 = time.perf_counter()
    d = synthesize(spec=spec)
    full = time.perf_counter() - t0
    best = min(walls)
    default = preset_spec("clearance")
    dwalls = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        dd = synthesize(spec=default)
        dwalls.append((time.perf_counter() - t0, dd.solve_time_s))
    dbest = min(dwalls)
    print(f"default design ({default.name}, {default.rule_form}) incl. certificate: best of {args.repeat}:"
          f" {dbest[0]:.2f} s wall ({dbest[1]:.2f} s in the solver), status {dd.status}, certified {dd.certified},"
          f" blend covered {dd.certificate['blend']['covered']}, comfort rule gamma^2 = {dd.gamma_joint ** 2:.3f}"
          f" (target <= 10 s: {'met' if dbest[0] <= 10 else 'NOT met'})")
    print(f"two-stage (the tool): best of {args.repeat}: {best[0]:.2f} s wall"
          f" (stage 1 {best[1]:.2f} s, stage 2: 16 rules {best[2]:.2f} s), status {st1}/{set(st2)},"
          f" gamma^2 = {4 * s1['t'] * sc.t0:.3f}")
    print(f"paper preset, synthesize() incl. certificate: {full:.2f} s, status {d.status}, gamma^2 ="
          f" {d.gamma ** 2:.3f}, certified {d.certified}; the default design takes {dbest[0] / full:.2f}x as long")
    if not args.no_baseline:
        wall, status, g2, n = literal_192(spec, sc, rules, spec.rho)
        print(f"baseline, literal formulation ({n} LMIs in one problem): {wall:.2f} s wall, status {status},"
              f" gamma^2 = {g2:.3f}")
        print(f"speed-up of the tool over the baseline: {wall / best[0]:.1f}x")


if __name__ == "__main__":
    main()
