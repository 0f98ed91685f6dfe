"""Write your own outer controller (a skyhook damper) and compare it with the passive car.

    python examples/custom_controller.py OUT_DIR

An outer controller is any object with a ``name`` and ``__call__(obs, car) -> (N, 4)`` desired
corner forces (N); the engine holds them for one RK4 step (zero-order hold). Writes
OUT_DIR/metrics.json.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from suspension.controllers.base import Observation, PassiveController
from suspension.model.batch import CarBatch
from suspension.model.params import Config
from suspension.model.road import parse_road
from suspension.registry import make_inner
from suspension.simulation.engine import simulate
from suspension.simulation.metrics import metrics


class Skyhook:
    """Force opposing the absolute vertical velocity of the body above each corner.

    The body velocity above corner i is heave rate + pitch rate * lever + roll rate * lever; the
    lever arms come from ``car.T`` (the (N, 4, 3) map from heave, pitch, roll to corner
    displacement), so one class serves any batch of vehicles.
    """

    name = "skyhook"

    def __init__(self, c_sky_ns_m: float = 3000.0, force_limit_n: float = 13350.0) -> None:
        self.c_sky_ns_m = c_sky_ns_m
        self.force_limit_n = force_limit_n

    def __call__(self, obs: Observation, car: CarBatch) -> np.ndarray:
        body_rates = obs.x[:, 7:10]  # heave, pitch, roll rates (x[7:14] are the rates of x[0:7])
        v_corner = np.einsum("nij,nj->ni", car.T, body_rates)  # (N, 4) body velocity over each corner
        return np.clip(-self.c_sky_ns_m * v_corner, -self.force_limit_n, self.force_limit_n)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path, help="folder for metrics.json (created)")
    args = ap.parse_args()

    cfg = Config()
    road = parse_road("mild")
    inner = make_inner("arc", cfg)
    table = {}
    for ctrl in (PassiveController(), Skyhook(force_limit_n=cfg.actuator.force_limit_n)):
        res = simulate(cfg.vehicle, road, ctrl, inner, duration_s=2.0, dt_s=1e-3)
        m = metrics(res)
        table[ctrl.name] = {k: m[k] for k in ("rms_body_accel_FR", "peak_deflection_FR", "rms_force_FR")}
        print(f"{ctrl.name:>8}: " + ", ".join(f"{k} {v:.4g}" for k, v in table[ctrl.name].items()))

    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "metrics.json").write_text(json.dumps(table, indent=1) + "\n")
    print(f"wrote {args.out / 'metrics.json'}")


if __name__ == "__main__":
    main()
