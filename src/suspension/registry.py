"""Factories that turn command-line names into outer controllers and inner loops."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from suspension.actuators.base import IdealActuator, InnerLoop
from suspension.controllers.base import OuterController, PassiveController
from suspension.exceptions import ParameterError
from suspension.model.params import Config

__all__ = ["make_controller", "make_inner", "fuzzy_controller", "fuzzy_design", "controller_from_design",
           "CONTROLLERS", "DESIGN_RULES", "INNER"]

CONTROLLERS = ("passive", "fuzzy-hinf", "hinf", "lqr", "backstepping")
INNER = ("ideal", "arc", "backstepping")
#: The controllers made from an LMI design, and the number of rules each one's design has.
DESIGN_RULES = {"fuzzy-hinf": 16, "hinf": 1}


def fuzzy_design(cfg: Config, design_path: str | Path | None = None, preset: str | None = None,
                 single_rule: bool = False, on_solve: Callable[[Any], None] | None = None) -> dict[str, Any]:
    """The checked design of a controller: a design file, or the cached design of ``preset``.

    A file is checked against ``cfg.vehicle`` and re-certified (:func:`~suspension.design.synthesis.load_design`)
    and must have the rules the controller blends: 1 for ``hinf`` (``single_rule``), 16 for
    ``fuzzy-hinf``. ``preset`` (default ``paper``) chooses a cached design; a file carries its own
    preset, so giving both is refused. ``on_solve(spec)`` is called before a design is solved (the
    CLI says so on stderr; the library does not print).

    Raises
    ------
    ParameterError
        Both ``design_path`` and ``preset`` given, or a file with the wrong number of rules (and
        every refusal of ``load_design``: ``DesignFileError``, ``NotCertifiedError``).
    """
    from suspension.controllers.statefbk import single_rule_spec
    from suspension.design.synthesis import cached_design, load_design, preset_spec

    name = "hinf" if single_rule else "fuzzy-hinf"
    if design_path is None:
        spec = preset_spec(preset or "paper", cfg.vehicle, cfg.actuator.force_limit_n)
        if single_rule:
            spec = single_rule_spec(spec)
        return cached_design(cfg.vehicle, spec, on_solve=on_solve)
    if preset is not None:
        raise ParameterError(f"--preset = {preset!r} with --design = {str(design_path)!r}: a design file"
                             " carries its own preset; give one or the other")
    data = load_design(design_path, cfg.vehicle)
    n_rules = data["gains"].shape[0]
    if n_rules != DESIGN_RULES[name]:
        other = {v: k for k, v in DESIGN_RULES.items()}.get(n_rules)
        hint = f"; it is a design for --controller {other}" if other else ""
        raise ParameterError(f"--design = {str(design_path)!r}: holds a {n_rules}-rule design; --controller"
                             f" {name} needs {DESIGN_RULES[name]} rule{'s' if DESIGN_RULES[name] > 1 else ''}{hint}")
    return data


def fuzzy_controller(cfg: Config, design_path: str | Path | None = None, preset: str | None = None,
                     single_rule: bool = False, on_solve: Callable[[Any], None] | None = None) -> OuterController:
    """The PDC controller of a design file, or of the cached design of ``preset`` (see :func:`fuzzy_design`)."""
    return controller_from_design(cfg, fuzzy_design(cfg, design_path, preset, single_rule, on_solve))


def controller_from_design(cfg: Config, data: dict[str, Any]) -> OuterController:
    """The PDC controller of a loaded design (:func:`suspension.design.synthesis.load_design`).

    The controller records the sha256 of the design file's bytes as ``design_sha256``.
    """
    from suspension.controllers.pdc import PDCController

    design = data["design"]
    name = "hinf" if design.gains.shape[0] == 1 else "fuzzy-hinf"
    return PDCController(design.gains, design.spec.membership, cfg.actuator.force_limit_n,
                         rules=data["rules"], name=name, design_sha256=data["sha256"])


def make_controller(name: str, cfg: Config, design_path: str | Path | None = None,
                    preset: str | None = None, on_solve: Callable[[Any], None] | None = None) -> OuterController:
    """Outer controller by name: passive, fuzzy-hinf, hinf, lqr, backstepping.

    ``design_path`` and ``preset`` apply to ``fuzzy-hinf`` and ``hinf`` only; given with another
    controller they are refused, not ignored. ``on_solve``: see :func:`fuzzy_design`.

    Raises
    ------
    ParameterError
        An unknown name, or an option the controller does not take.
    """
    if name not in CONTROLLERS:
        raise ParameterError(f"--controller = {name!r}: unknown; allowed: {', '.join(CONTROLLERS)}")
    if name not in DESIGN_RULES:
        for option, value in (("--design", design_path), ("--preset", preset)):
            if value is not None:
                raise ParameterError(f"{option} = {str(value)!r}: --controller {name} takes no LMI design;"
                                     f" only {' and '.join(DESIGN_RULES)} do")
    if name == "passive":
        return PassiveController()
    if name in DESIGN_RULES:
        return fuzzy_controller(cfg, design_path, preset, single_rule=name == "hinf", on_solve=on_solve)
    if name == "lqr":
        from suspension.controllers.statefbk import lqr_controller

        return lqr_controller(cfg.vehicle, cfg.actuator.force_limit_n)
    from suspension.controllers.backstepping import BacksteppingController

    return BacksteppingController(cfg.vehicle, force_limit_n=cfg.actuator.force_limit_n)


def make_inner(name: str, cfg: Config) -> InnerLoop:
    """Inner loop by name: ideal, arc, backstepping."""
    if name == "ideal":
        return IdealActuator(cfg.actuator.force_limit_n)
    if name in ("arc", "backstepping"):
        from suspension.actuators.hydraulic import HydraulicInnerLoop

        return HydraulicInnerLoop(cfg.actuator, cfg.arc, law=name)
    raise ParameterError(f"--inner = {name!r}: unknown; allowed: {', '.join(INNER)}")
