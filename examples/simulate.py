"""Simulate one controller on one road, print its metrics and save a figure.

    python examples/simulate.py OUT_DIR [--controller lqr] [--road mild]

Writes OUT_DIR/panels.png. Runs in a few seconds (LQR and passive need no LMI design).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from suspension.analysis.plots import plot_panels
from suspension.design import DesignCache
from suspension.model.params import Config
from suspension.model.road import parse_road
from suspension.registry import DESIGN_RULES, design_for, make_controller, make_inner
from suspension.simulation.engine import simulate
from suspension.simulation.metrics import metrics


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path, help="folder for panels.png (created)")
    ap.add_argument("--controller", default="lqr", help="passive, lqr, backstepping, hinf, fuzzy-hinf")
    ap.add_argument("--road", default="mild", help="a road spec, e.g. mild, bump:height_m=0.05")
    args = ap.parse_args()

    cfg = Config()  # the paper's Table 2/3 car, actuator and ARC gains
    road = parse_road(args.road)
    inner = make_inner("arc", cfg)  # electrohydraulic actuator under ARC force tracking
    # an H-inf design is solved once and kept here (the default car's designs ship with the package:
    # checked and re-certified, not solved)
    cache = DesignCache(args.out / "design-cache")
    runs = {}
    for name in ("passive", args.controller):
        design = design_for(name, cfg, cache=cache) if name in DESIGN_RULES else None  # LMIs, certified
        runs[name] = simulate(cfg.vehicle, road, make_controller(name, cfg, design=design), inner,
                              duration_s=2.0, dt_s=1e-3)

    for name, res in runs.items():
        m = metrics(res)
        print(f"{name:>12}: RMS FR body accel {m['rms_body_accel_FR']:.3f} m/s^2,"
              f" peak FR deflection {m['peak_deflection_FR']:.4f} m,"
              f" bump-stop contacts {m['bumpstop_contacts_total']}")

    args.out.mkdir(parents=True, exist_ok=True)
    plot_panels(runs, args.out / "panels.png", title=f"{args.controller} on {args.road}",
                rattle_limit_m=cfg.vehicle.rattle_limit_m)
    print(f"wrote {args.out / 'panels.png'}")


if __name__ == "__main__":
    main()
