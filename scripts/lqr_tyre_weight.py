"""The measurement that chose the LQR baseline's tyre-load weight (``[lqr] tyre_load_ref_n``).

The goal: the smallest tyre-load weight (the largest ``tyre_load_ref_n``) for which the LQR's RMS
dynamic tyre load on an ISO 8608 class C road at 20 m/s is no worse than the passive car's at every
corner (mean over seeds 0, 1, 2), through the ideal actuator and through the hydraulic actuator
under ARC; the other weights are the config's. For each reference of the grid (and the ``[lqr]``
default of the config) it prints, against the passive car on the same roads: the worst corner's
ratio of RMS dynamic tyre load, the worst corner's ratio of ISO 2631 Wk-weighted RMS body
acceleration, and the worst corner's ratio of RMS suspension deflection.

    .venv/bin/python scripts/lqr_tyre_weight.py [--config F] [--duration 20] [--refs 1e7,3000,...]
"""

from __future__ import annotations

import argparse
import os

import numpy as np


def _means(res, seeds: int) -> dict[str, np.ndarray]:
    from suspension.model.params import CORNERS
    from suspension.simulation.metrics import metrics

    res.check()  # a diverged run is not a result
    out = {}
    for key in ("dynamic_tyre_load_ratio", "wk_rms_body_accel", "rms_deflection"):
        out[key] = np.mean([[metrics(res, i)[f"{key}_{c}"] for c in CORNERS] for i in range(seeds)], axis=0)
    return out


def measure(cfg, refs, *, duration_s: float = 20.0, seeds: int = 3, speed_mps: float = 20.0,
            road_class: str = "C") -> list[dict]:
    """One row per (reference, inner loop): the worst-corner ratios to the passive car."""
    from suspension.controllers.base import PassiveController
    from suspension.controllers.statefbk import lqr_controller
    from suspension.model.road import parse_road
    from suspension.registry import make_inner
    from suspension.simulation.engine import simulate

    roads = [parse_road(f"iso8608:{road_class}", speed_mps=speed_mps, seed=s, duration_s=duration_s)
             for s in range(seeds)]
    passive = _means(simulate(cfg.vehicle, roads, PassiveController(), make_inner("ideal", cfg),
                              duration_s=duration_s), seeds)
    rows = []
    for ref in refs:
        ctrl = lqr_controller(cfg.vehicle, cfg.actuator.force_limit_n,
                              weights={**cfg.lqr.weights(), "tyre_load_ref_n": ref})
        for inner in ("ideal", "arc"):
            m = _means(simulate(cfg.vehicle, roads, ctrl, make_inner(inner, cfg), duration_s=duration_s), seeds)
            ratio = {k: float(np.max(m[k] / passive[k])) for k in m}
            rows.append({"tyre_load_ref_n": ref, "inner": inner, "tyre_load_ratio": ratio["dynamic_tyre_load_ratio"],
                         "wk_accel_ratio": ratio["wk_rms_body_accel"], "deflection_ratio": ratio["rms_deflection"]})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", help="a config TOML (default: the default car and [lqr] weights)")
    ap.add_argument("--duration", type=float, default=20.0, help="simulated seconds per seed (default 20)")
    ap.add_argument("--refs", default="1e7,30000,10000,5000,3000,2000,1500,1000,700,500",
                    help="tyre_load_ref_n values to try, N (default: 1e7 = no term, down to 500)")
    args = ap.parse_args()
    os.environ.setdefault("SUSPENSION_CACHE", os.path.expanduser("~/.cache/suspension"))
    from suspension.model.params import Config, load_config

    cfg = load_config(args.config) if args.config else Config()
    refs = [float(r) for r in args.refs.split(",")]
    rows = measure(cfg, refs, duration_s=args.duration)
    print(f"ISO 8608 class C, 20 m/s, {args.duration:g} s, seeds 0-2 (mean); worst corner's ratio to passive")
    print(f"{'tyre_load_ref_n (N)':>20} {'inner':>6} {'tyre load':>10} {'Wk accel':>9} {'deflection':>11}  no worse")
    for r in rows:
        print(f"{r['tyre_load_ref_n']:>20g} {r['inner']:>6} {r['tyre_load_ratio']:>10.3f} {r['wk_accel_ratio']:>9.3f}"
              f" {r['deflection_ratio']:>11.3f}  {'yes' if r['tyre_load_ratio'] <= 1.0 else 'no'}")
    ok = [ref for ref in refs if all(r["tyre_load_ratio"] <= 1.0 for r in rows if r["tyre_load_ref_n"] == ref)]
    print(f"largest reference (smallest weight) meeting the goal through both inner loops: "
          f"{max(ok):g} N" if ok else "no reference of the grid meets the goal")
    print(f"[lqr] tyre_load_ref_n of this config: {cfg.lqr.tyre_load_ref_n:g} N")


if __name__ == "__main__":
    main()
