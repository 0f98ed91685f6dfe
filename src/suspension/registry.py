"""The one name -> factory registry of outer controllers and inner loops, used by the CLI, the
studies and the paper's reproduction.

Design time is apart from run time: a controller made from an LMI design (``fuzzy-hinf``,
``hinf``) takes a certified :class:`~suspension.design.Design`; it never solves, reads a cache or
writes a file. :func:`design_for` is the one place that turns "a design file, or a preset from a
cache" into a Design, and the cache is an object the caller (an application) made.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from suspension.exceptions import NotCertifiedError, ParameterError
from suspension.model.params import Config
from suspension.validation import check_callable, check_path, check_type, short_repr

if TYPE_CHECKING:  # annotations only: each layer is imported when it is needed (the CLI's start-up reads
    # the names below, and only a run imports numpy and the compiled core)
    from suspension.actuators.base import InnerLoop
    from suspension.controllers.base import OuterController
    from suspension.design import Design, DesignCache, HinfSpec

__all__ = ["make_controller", "make_inner", "design_for", "design_spec", "check_design_for",
           "controller_from_design", "CONTROLLERS", "DESIGN_RULES", "INNER"]

#: Every outer controller's name, once: the CLI's choices and the studies' allowed values.
CONTROLLERS = ("passive", "fuzzy-hinf", "hinf", "lqr", "backstepping")
#: Every inner loop's name, once.
INNER = ("ideal", "arc", "backstepping")
#: The controllers made from an LMI design, and the number of rules each one's design has.
DESIGN_RULES = {"fuzzy-hinf": 16, "hinf": 1}


def _rules_text(n: int) -> str:
    return f"{n} rule{'s' if n > 1 else ''}"


def _check_name(name: str) -> None:
    if not isinstance(name, str) or name not in CONTROLLERS:
        raise ParameterError(f"controller = {short_repr(name)}: unknown; allowed: {', '.join(CONTROLLERS)}")


def _check_cfg(cfg: object) -> Config:
    return check_type("cfg", cfg, Config, "a suspension.model.params.Config (e.g. Config() or load_config(path))")


def design_spec(name: str, cfg: Config, preset: str | None = None) -> HinfSpec:
    """The LMI specification of controller ``name`` from ``preset``: 16 rules for ``fuzzy-hinf``,
    the single-rule (Chen & Guo style) variant for ``hinf``; then the config's ``[design]``
    overrides (:func:`suspension.design.overrides.apply_overrides`, named ``<preset>+overrides``).

    Parameters
    ----------
    name : {"fuzzy-hinf", "hinf"}
    cfg : Config
        Its vehicle and actuator force limit shape the ``physical`` preset.
    preset : {"clearance", "paper", "physical"}, optional
        Default :data:`~suspension.design.spec.DEFAULT_PRESET` (``clearance``).

    Returns
    -------
    HinfSpec

    Raises
    ------
    ParameterError
        ``name`` is not made from a design, ``preset`` is unknown, or a ``[design]`` override is
        refused (``design.<field> = value: ...``).

    Examples
    --------
    >>> from suspension.model.params import Config
    >>> len(design_spec("hinf", Config()).rules)
    1
    >>> design_spec("fuzzy-hinf", Config.from_dict({"design": {"delta_m": 0.02}})).delta_m
    0.02
    """
    from suspension.design import preset_spec
    from suspension.design.overrides import apply_overrides
    from suspension.design.spec import DEFAULT_PRESET, single_rule_spec
    from suspension.model.fuzzy import check_membership_for

    _check_name(name)
    _check_cfg(cfg)
    if name not in DESIGN_RULES:
        raise ParameterError(f"controller = {name!r}: takes no LMI design; only {' and '.join(DESIGN_RULES)} do")
    spec = preset_spec(preset or DEFAULT_PRESET, cfg.vehicle, cfg.actuator.force_limit_n, actuator=cfg.actuator,
                       arc=cfg.arc)
    spec = apply_overrides(single_rule_spec(spec) if name == "hinf" else spec, cfg.design)
    # before any solve: breakpoints beyond the stops (the paper's absolute 0.06 m on a short-stroke car)
    where = "design.membership" if dict(cfg.design.membership) else f"preset {spec.name!r}: membership"
    check_membership_for(spec.membership, cfg.vehicle, where)
    return spec


def check_design_for(name: str, cfg: Config, design: Design) -> None:
    """Refuse a design controller ``name`` cannot use with ``cfg``.

    Parameters
    ----------
    name : {"fuzzy-hinf", "hinf"}
    cfg : Config
    design : Design

    Raises
    ------
    NotCertifiedError
        The design's certificate failed (or it has none).
    ParameterError
        The design has another rule count than ``name`` blends (16 or 1), or was made for another
        vehicle (:class:`~suspension.exceptions.DesignFileError`, naming the field).

    Examples
    --------
    >>> from suspension.model.params import Config
    >>> try:
    ...     check_design_for("hinf", Config(), None)
    ... except ParameterError as exc:
    ...     print(str(exc)[:40])
    design = None: controller 'hinf' needs a
    """
    from suspension.design import Design, check_design_vehicle

    _check_name(name)
    if name not in DESIGN_RULES:
        raise ParameterError(f"controller = {name!r}: takes no LMI design; only {' and '.join(DESIGN_RULES)} do")
    _check_cfg(cfg)
    if not isinstance(design, Design):
        raise ParameterError(f"design = {design!r}: controller {name!r} needs a certified Design (from"
                             " suspension.design.load_design or DesignCache.get_or_solve)")
    where = f"design {design.source_path!r}" if design.source_path else f"design {design.spec.name!r}"
    if not design.certified:
        failed = ", ".join(design.certificate.get("failed", [])) or "no certificate"
        raise NotCertifiedError(f"{where}: not certified (failed: {failed}); an uncertified design is never used")
    want = DESIGN_RULES[name]
    if design.n_rules != want:
        other = {v: k for k, v in DESIGN_RULES.items()}.get(design.n_rules)
        hint = f"; it is a design for controller {other!r}" if other else ""
        raise ParameterError(f"{where}: holds a {design.n_rules}-rule design; controller {name!r} needs"
                             f" {_rules_text(want)}{hint}")
    check_design_vehicle(design, cfg.vehicle, design.vehicle, where=where)


def design_for(name: str, cfg: Config, *, design_path: str | Path | None = None, preset: str | None = None,
               cache: DesignCache | None = None,
               on_solve: Callable[[HinfSpec], None] | None = None) -> Design:
    """The checked design of controller ``name``: a design file, or ``preset``'s design from ``cache``.

    A file is checked against ``cfg.vehicle`` and re-certified (:func:`~suspension.design.load_design`)
    and must have the rules the controller blends: 1 for ``hinf``, 16 for ``fuzzy-hinf``. Without a
    file, ``preset`` (default ``paper``) chooses the design, which ``cache`` holds or solves once
    (``on_solve(spec)`` is called first). A file carries its own preset, so giving both is refused.

    Parameters
    ----------
    name : {"fuzzy-hinf", "hinf"}
    cfg : Config
    design_path : str or Path, optional
        A design file (``suspension design --out``).
    preset : {"clearance", "paper", "physical"}, optional
        Default ``clearance``.
    cache : DesignCache, optional
        Needed when no file is given; the library has no default location.
    on_solve : callable, optional
        Called with the spec before a solve.

    Returns
    -------
    Design
        Certified, for ``cfg.vehicle``, with the rule count ``name`` needs.

    Raises
    ------
    ParameterError
        Both ``design_path`` and ``preset`` given, no file and no cache, a controller that takes no
        design, or a design with the wrong number of rules (and every refusal of ``load_design``:
        ``DesignFileError``, ``NotCertifiedError``).

    Examples
    --------
    >>> from suspension.design import DesignCache
    >>> from suspension.model.params import Config
    >>> d = design_for("fuzzy-hinf", Config(), cache=DesignCache.from_environment())  # once: ~20 s
    >>> d.n_rules, make_controller("fuzzy-hinf", Config(), design=d).name
    (16, 'fuzzy-hinf')
    >>> design_for("lqr", Config())
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: controller = 'lqr': takes no LMI design; only ... do
    """
    from suspension.design import DesignCache, load_design

    _check_name(name)
    _check_cfg(cfg)
    if design_path is not None:
        check_path("design_path", design_path)
    if cache is not None:
        check_type("cache", cache, DesignCache, "a suspension.design.DesignCache (DesignCache.from_environment())")
    if on_solve is not None:
        check_callable("on_solve", on_solve, "a callable (spec) -> None")
    if name not in DESIGN_RULES:
        for option, value in (("design_path", design_path), ("preset", preset)):
            if value is not None:
                raise ParameterError(f"{option} = {str(value)!r}: controller {name!r} takes no LMI design;"
                                     f" only {' and '.join(DESIGN_RULES)} do")
        raise ParameterError(f"controller = {name!r}: takes no LMI design; only {' and '.join(DESIGN_RULES)} do")
    if design_path is None:
        spec = design_spec(name, cfg, preset)
        if cache is None:
            raise ParameterError(f"cache = None: controller {name!r} with preset {spec.name!r} needs a design"
                                 " file (design_path) or a DesignCache to hold the solved design")
        design = cache.get_or_solve(cfg.vehicle, spec, on_solve=on_solve)
    else:
        if preset is not None:
            raise ParameterError(f"preset = {preset!r} with design_path = {str(design_path)!r}: a design file"
                                 " carries its own preset; give one or the other")
        design = load_design(design_path, cfg.vehicle)
    check_design_for(name, cfg, design)
    return design


def controller_from_design(cfg: Config, design: Design) -> OuterController:
    """The PDC controller of a certified design: ``hinf`` for one rule, ``fuzzy-hinf`` for 16.

    The controller records the sha256 of the design file (``design.source_sha256``) as
    ``design_sha256``.

    Parameters
    ----------
    cfg : Config
    design : Design

    Returns
    -------
    PDCController

    Raises
    ------
    ParameterError
        See :func:`check_design_for`.

    Examples
    --------
    >>> from suspension.design import DesignCache, preset_spec
    >>> from suspension.model.params import Config
    >>> design = DesignCache.from_environment().get_or_solve(Config().vehicle, preset_spec("paper"))  # once: ~20 s
    >>> type(controller_from_design(Config(), design)).__name__
    'PDCController'
    """
    from suspension.controllers.pdc import PDCController
    from suspension.design import Design

    _check_cfg(cfg)
    n = design.n_rules if isinstance(design, Design) else 16
    name = {v: k for k, v in DESIGN_RULES.items()}.get(n, "fuzzy-hinf")
    check_design_for(name, cfg, design)
    return PDCController(design.gains, design.spec.membership, cfg.actuator.force_limit_n,
                         rules=design.rules, name=name, design_sha256=design.source_sha256,
                         design_preset=design.spec.name)


def make_controller(name: str, cfg: Config, design: Design | None = None) -> OuterController:
    """Outer controller by name: passive, fuzzy-hinf, hinf, lqr, backstepping.

    ``fuzzy-hinf`` and ``hinf`` take a certified ``design`` (:func:`design_for`); nothing here
    solves, caches or writes. Given with another controller, ``design`` is refused, not ignored.
    ``lqr`` takes its cost weights from ``cfg.lqr``, ``backstepping`` every field of
    ``cfg.backstepping`` by name.

    Parameters
    ----------
    name : str
        One of :data:`CONTROLLERS`.
    cfg : Config
    design : Design, optional
        Required for ``fuzzy-hinf`` (16 rules) and ``hinf`` (1 rule), for ``cfg.vehicle``.

    Returns
    -------
    OuterController

    Raises
    ------
    ParameterError
        An unknown name, a design given to a controller that takes none, or a missing, uncertified,
        wrong-rule-count or other-vehicle design (see :func:`check_design_for`).

    Examples
    --------
    >>> from suspension.model.params import Config
    >>> make_controller("passive", Config()).name
    'passive'
    >>> make_controller("lqr", Config()).gains.shape
    (1, 4, 14)
    """
    _check_name(name)
    _check_cfg(cfg)
    if name not in DESIGN_RULES:
        if design is not None:
            raise ParameterError(f"design = {getattr(design, 'source_path', None) or design!r}: controller"
                                 f" {name!r} takes no LMI design; only {' and '.join(DESIGN_RULES)} do")
    if name == "passive":
        from suspension.controllers.base import PassiveController

        return PassiveController()
    if name in DESIGN_RULES:
        check_design_for(name, cfg, design)
        return controller_from_design(cfg, design)
    if name == "lqr":
        from suspension.controllers.statefbk import lqr_controller

        return lqr_controller(cfg.vehicle, cfg.actuator.force_limit_n, weights=cfg.lqr.weights())
    from suspension.controllers.backstepping import BacksteppingController

    return BacksteppingController(cfg.vehicle, force_limit_n=cfg.actuator.force_limit_n,
                                  **cfg.backstepping.to_dict())


def make_inner(name: str, cfg: Config) -> InnerLoop:
    """Inner loop by name: ideal, arc, backstepping.

    Parameters
    ----------
    name : str
        One of :data:`INNER`.
    cfg : Config

    Returns
    -------
    InnerLoop

    Raises
    ------
    ParameterError
        An unknown name.

    Examples
    --------
    >>> from suspension.model.params import Config
    >>> make_inner("ideal", Config()).__class__.__name__
    'IdealActuator'
    """
    _check_cfg(cfg)
    if name == "ideal":
        from suspension.actuators.base import IdealActuator

        return IdealActuator(cfg.actuator.force_limit_n)
    if name in ("arc", "backstepping"):
        from suspension.actuators.hydraulic import HydraulicInnerLoop

        return HydraulicInnerLoop(cfg.actuator, cfg.arc, law=name)
    raise ParameterError(f"inner = {short_repr(name)}: unknown; allowed: {', '.join(INNER)}")
