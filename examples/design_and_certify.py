"""Synthesize an H-infinity state-feedback design, print its certificate, save it and load it back.

    python examples/design_and_certify.py OUT_DIR [--rules 1|16]

Writes OUT_DIR/design.json. The single-rule design (default) solves in seconds; ``--rules 16`` is
the paper's fuzzy design (one LMI per rule, longer).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from suspension.controllers.statefbk import single_rule_spec
from suspension.design import load_design, preset_spec, save_design, synthesize
from suspension.model.params import Config
from suspension.registry import controller_from_design


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path, help="folder for design.json (created)")
    ap.add_argument("--rules", type=int, choices=(1, 16), default=1)
    args = ap.parse_args()

    cfg = Config()
    spec = preset_spec("paper", cfg.vehicle, cfg.actuator.force_limit_n)
    if args.rules == 1:
        spec = single_rule_spec(spec)
    design = synthesize(cfg.vehicle, spec)  # LMIs solved, then certified in numpy

    print(f"{spec.name}: gamma = {design.gamma:.4g}, solver {design.solver}, {design.solve_time_s:.2f} s")
    for check, info in design.certificate["checks"].items():
        print(f"  {'pass' if info['passed'] else 'FAIL'}  {check:<28} figure {info['figure']:.4g}")
    print(f"certified: {design.certified}")

    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "design.json"
    save_design(design, path)
    loaded = load_design(path, cfg.vehicle)  # the same type, checked against the car and re-certified
    controller = controller_from_design(cfg, loaded)
    print(f"wrote {path}; loaded as controller {controller.name!r} ({loaded.n_rules} rule(s))")


if __name__ == "__main__":
    main()
