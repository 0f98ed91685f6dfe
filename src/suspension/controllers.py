"""Factories that turn command-line names into outer controllers and inner loops."""

from __future__ import annotations

from pathlib import Path

from .engine import IdealActuator, InnerLoop, OuterController, PassiveController
from .params import Config, ParameterError

__all__ = ["make_controller", "make_inner"]


def make_controller(name: str, cfg: Config, design_path: str | Path | None = None) -> OuterController:
    """Outer controller by name: passive, fuzzy-hinf, hinf, lqr, backstepping."""
    if name == "passive":
        return PassiveController()
    raise ParameterError(f"--controller = {name!r}: unknown; allowed: passive")


def make_inner(name: str, cfg: Config) -> InnerLoop:
    """Inner loop by name: ideal, arc, backstepping."""
    if name == "ideal":
        return IdealActuator()
    raise ParameterError(f"--inner = {name!r}: unknown; allowed: ideal")
