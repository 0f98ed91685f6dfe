"""Factories that turn command-line names into outer controllers and inner loops."""

from __future__ import annotations

import sys
from pathlib import Path

from .engine import IdealActuator, InnerLoop, OuterController, PassiveController
from .params import Config, ParameterError

__all__ = ["make_controller", "make_inner", "fuzzy_controller", "controller_from_design"]

CONTROLLERS = ("passive", "fuzzy-hinf", "hinf", "lqr", "backstepping")
INNER = ("ideal", "arc", "backstepping")


def _note_solve(spec) -> None:
    sys.stderr.write(f"computing the {spec.name} LMI design once (it is cached afterwards)...\n")


def fuzzy_controller(cfg: Config, design_path: str | Path | None = None, preset: str = "paper",
                     single_rule: bool = False) -> OuterController:
    """The PDC controller of a design file, or of the cached design of ``preset``."""
    from .statefbk import single_rule_spec
    from .synthesis import cached_design, load_design, preset_spec

    if design_path is not None:
        data = load_design(design_path)
    else:
        spec = preset_spec(preset, cfg.vehicle, cfg.actuator.force_limit_n)
        if single_rule:
            spec = single_rule_spec(spec)
        data = cached_design(cfg.vehicle, spec, on_solve=_note_solve)
    return controller_from_design(cfg, data)


def controller_from_design(cfg: Config, data: dict) -> OuterController:
    """The PDC controller of a loaded design dict (:func:`suspension.synthesis.load_design`)."""
    from .fuzzy import Membership, PDCController

    mem = data["preset"].get("membership") or {}
    membership = Membership(**mem) if mem else Membership()
    name = "hinf" if data["gains"].shape[0] == 1 else "fuzzy-hinf"
    return PDCController(data["gains"], membership, cfg.actuator.force_limit_n, rules=data["rules"],
                         name=name)


def make_controller(name: str, cfg: Config, design_path: str | Path | None = None,
                    preset: str = "paper") -> OuterController:
    """Outer controller by name: passive, fuzzy-hinf, hinf, lqr, backstepping."""
    if name == "passive":
        return PassiveController()
    if name == "fuzzy-hinf":
        return fuzzy_controller(cfg, design_path, preset)
    if name == "hinf":
        return fuzzy_controller(cfg, design_path, preset, single_rule=True)
    if name == "lqr":
        from .statefbk import lqr_controller

        return lqr_controller(cfg.vehicle, cfg.actuator.force_limit_n)
    if name == "backstepping":
        from .backstepping import BacksteppingController

        return BacksteppingController(cfg.vehicle, force_limit_n=cfg.actuator.force_limit_n)
    raise ParameterError(f"--controller = {name!r}: unknown; allowed: {', '.join(CONTROLLERS)}")


def make_inner(name: str, cfg: Config) -> InnerLoop:
    """Inner loop by name: ideal, arc, backstepping."""
    if name == "ideal":
        return IdealActuator(cfg.actuator.force_limit_n)
    if name in ("arc", "backstepping"):
        from .actuator import HydraulicInnerLoop

        return HydraulicInnerLoop(cfg.actuator, cfg.arc, law=name)
    raise ParameterError(f"--inner = {name!r}: unknown; allowed: {', '.join(INNER)}")


