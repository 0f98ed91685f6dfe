"""One scenario: everything a run is made of, in one frozen, validated record.

A :class:`Scenario` holds the run's configuration (vehicle, actuator, ARC, LQR and backstepping
gains, the ``[design]`` spec overrides), the outer controller as a :class:`ControllerChoice`
(registry name, label, design preset or design file), the inner loop, the road (with its speed),
the step and duration, the outputs asked for (:class:`Outputs`) and the plant the controller is
designed for. It is built in one place, :func:`make_scenario`, from a config and the command
line's values, or from a study's row (:func:`suspension.studies.study.row_scenario`), and checked
there, before any design is loaded or solved: every command (``simulate``, ``compare``,
``sweep``, ``assess``, ``reproduce``) is parse -> scenario -> run -> write.

The design plant (one rule, every command)
------------------------------------------
Every outer controller is made for the **design plant**: the vehicle, actuator and ARC values of
the command's base configuration (``--config``; in a sweep, ``--config`` with the study's fixed
values over it). Its own gains (``lqr.*``, ``backstepping.*``, the ``[design]`` overrides, the
preset or design file) are the scenario's. A design file must be made for the design plant, or
it is refused naming the field that differs. A scenario whose plant differs from the design
plant (only a sweep row that changes a ``vehicle.*`` value) runs the controller made for the
design plant, as a real car's controller would meet a heavier load, and says so:
:attr:`Scenario.design_certified_for_plant` is ``True`` when a fuzzy-hinf/hinf design's
certificate was computed for the plant the scenario runs, ``False`` when the row's vehicle is
another (the sweep table's ``design_certified_for_plant`` column), ``None`` for a controller
without an LMI design.

Examples
--------
>>> from suspension.model.params import Config
>>> s = make_scenario(Config(), controller="lqr", road="bump:height_m=0.05", duration_s=1.0)
>>> s.controller.label, s.inner, type(s.road).__name__, s.n_steps
('lqr', 'ideal', 'BumpRoad', 1000)
>>> parse_controller_choices("passive,paper=fuzzy-hinf@paper,fuzzy-hinf")[1]
ControllerChoice(name='fuzzy-hinf', label='paper', preset='paper', design_path=None)
"""

from __future__ import annotations

import dataclasses
import functools
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from suspension.design.presets import PRESETS
from suspension.exceptions import ParameterError
from suspension.model.params import Config
from suspension.registry import CONTROLLERS, DESIGN_RULES, INNER
from suspension.validation import check_type, short_repr

if TYPE_CHECKING:  # annotations only
    from suspension.design import Design, DesignCache, HinfSpec
    from suspension.model.road import Road
    from suspension.simulation.results import Results

__all__ = ["ControllerChoice", "Outputs", "Scenario", "make_scenario", "parse_controller_choice",
           "parse_controller_choices", "build_controllers", "build_controller", "design_of", "controller_config",
           "design_certified_for_plant", "CHOICE_SYNTAX"]

#: How a controller is written where a command takes several (``compare``, ``assess``).
CHOICE_SYNTAX = "[LABEL=]NAME[@PRESET|@DESIGN.json]"
_OPTIONS = {"controllers": "controllers", "design_path": "design_path", "preset": "preset",
            "duration_s": "duration_s", "dt_s": "dt_s", "road": "road", "speed_mps": "speed_mps", "seed": "seed",
            "inner": "inner", "format": "format", "decimate": "decimate", "animate": "animate",
            "animate_exaggeration": "animate_exaggeration", "controller": "controller"}


def _opt(names: Mapping[str, str] | None, key: str) -> str:
    return (names or {}).get(key, _OPTIONS[key])


@dataclass(frozen=True)
class ControllerChoice:
    """An outer controller of a scenario: its registry name, its label and where its design comes from.

    Attributes
    ----------
    name : str
        One of :data:`suspension.registry.CONTROLLERS`.
    label : str
        Its name in tables, legends and provenance (default ``name``; unique within a command).
    preset : str or None
        The design preset of ``fuzzy-hinf``/``hinf`` (:data:`suspension.design.presets.PRESETS`);
        ``None``: the default preset (or ``design_path``).
    design_path : str or None
        A design file (``suspension design --out``) for ``fuzzy-hinf``/``hinf``.

    Raises
    ------
    ParameterError
        An unknown name or preset, a preset or file for a controller without an LMI design, both
        a preset and a file, an empty label or one with ``,``, ``=`` or ``@``.

    Examples
    --------
    >>> ControllerChoice("fuzzy-hinf", preset="paper").label
    'fuzzy-hinf@paper'
    >>> ControllerChoice("lqr", preset="paper")
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: controller lqr@paper: lqr takes no LMI design (no @PRESET or @FILE); ...
    """

    name: str
    label: str = ""
    preset: str | None = None
    design_path: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or self.name not in CONTROLLERS:
            raise ParameterError(f"controller = {short_repr(self.name)}: unknown; allowed: {', '.join(CONTROLLERS)}")
        if self.design_path is not None:
            object.__setattr__(self, "design_path", str(self.design_path))
        at = self.preset if self.preset is not None else self.design_path
        default = self.name if at is None else f"{self.name}@{at}"
        if not self.label:
            object.__setattr__(self, "label", default)
        if not isinstance(self.label, str) or not self.label.strip() or self.label != self.label.strip() \
                or (self.label != default and any(c in self.label for c in ",=@")):
            raise ParameterError(f"label = {short_repr(self.label)}: a controller's label is a non-empty text"
                                 " without ',', '=' or '@'")
        if self.label in CONTROLLERS and self.label != self.name:
            raise ParameterError(f"label = {self.label!r}: the name of another controller; give {self.name} a label"
                                 " of its own")
        if at is not None and self.name not in DESIGN_RULES:
            raise ParameterError(f"controller {self.label}: {self.name} takes no LMI design (no @PRESET or @FILE);"
                                 f" only {' and '.join(DESIGN_RULES)} do")
        if self.preset is not None and self.design_path is not None:
            raise ParameterError(f"controller {self.label}: preset = {self.preset!r} with design file"
                                 f" {self.design_path!r}: a design file carries its own preset; give one or the other")
        if self.preset is not None and self.preset not in PRESETS:
            raise ParameterError(f"controller {self.label}: preset = {short_repr(self.preset)}: unknown; allowed:"
                                 f" {', '.join(PRESETS)}")

    @property
    def takes_design(self) -> bool:
        """Whether the controller is made from an LMI design (``fuzzy-hinf``, ``hinf``)."""
        return self.name in DESIGN_RULES


def parse_controller_choice(text: str, option: str = "controller", *, within: str | None = None) -> ControllerChoice:
    """One controller written ``[LABEL=]NAME[@PRESET|@DESIGN.json]`` (:data:`CHOICE_SYNTAX`).

    ``@X`` is a preset when ``X`` is one of :data:`~suspension.design.presets.PRESETS`, else a
    design file (write ``./paper`` for a file named like a preset). Without ``LABEL=`` the label
    is the text as written (``fuzzy-hinf@paper``).

    Parameters
    ----------
    text : str
    option : str
        The option or field it came from, for messages.
    within : str, optional
        The whole list ``text`` is an item of, shown in messages instead of ``text``.

    Returns
    -------
    ControllerChoice

    Raises
    ------
    ParameterError
        Naming ``option``, the text and what is allowed.

    Examples
    --------
    >>> parse_controller_choice("mine=fuzzy-hinf@paper")
    ControllerChoice(name='fuzzy-hinf', label='mine', preset='paper', design_path=None)
    >>> parse_controller_choice("fuzzy-hinf@no/such.json")
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: controller = 'fuzzy-hinf@no/such.json': @no/such.json is neither a ...
    """
    if not isinstance(text, str):
        raise ParameterError(f"{option} = {short_repr(text)}: must be text {CHOICE_SYNTAX}")
    shown = text if within is None else within
    item = text.strip()
    label, eq, rest = item.partition("=")
    if not eq:
        label, rest = "", item
    label, rest = label.strip(), rest.strip()
    if eq and not label:
        raise ParameterError(f"{option} = {shown!r}: an empty label before '='; write {CHOICE_SYNTAX}")
    if eq and not re.fullmatch(r"[A-Za-z0-9_.+-]+", label):  # a label is a column value and a legend entry
        raise ParameterError(f"{option} = {shown!r}: label {label!r} may hold letters, digits and _ . + - only")
    name, at, where = rest.partition("@")
    name, where = name.strip(), where.strip()
    if name not in CONTROLLERS:
        raise ParameterError(f"{option} = {shown!r}: unknown controller {name!r}; allowed: {', '.join(CONTROLLERS)}"
                             f" (written {CHOICE_SYNTAX})")
    if at and not where:
        raise ParameterError(f"{option} = {shown!r}: nothing after '@'; give a preset ({', '.join(PRESETS)}) or a"
                             " design file")
    preset = where if at and where in PRESETS else None
    path = where if at and where not in PRESETS else None
    if path is not None and not Path(path).exists():
        raise ParameterError(f"{option} = {shown!r}: @{path} is neither a design preset ({', '.join(PRESETS)}) nor an"
                             " existing design file")
    try:
        return ControllerChoice(name, label or item, preset, path)
    except ParameterError as exc:
        raise ParameterError(f"{option} = {shown!r}: {exc}") from None


def parse_controller_choices(spec: str | Sequence[str] | Sequence[ControllerChoice],
                             option: str = "controllers") -> tuple[ControllerChoice, ...]:
    """The controllers of a comma-separated list, each :func:`parse_controller_choice`; labels unique.

    A controller may be listed more than once with different designs, each with its own label:
    ``passive,paper=fuzzy-hinf@paper,fuzzy-hinf`` (labels ``passive``, ``paper``, ``fuzzy-hinf``).

    Parameters
    ----------
    spec : str or sequence
        ``"passive,lqr,fuzzy-hinf@paper"``, or its items, or :class:`ControllerChoice` objects.
    option : str
        The option the list came from (the CLI: ``--controllers``).

    Returns
    -------
    tuple of ControllerChoice

    Raises
    ------
    ParameterError
        An empty list or item, an unknown name or preset, a label used twice.

    Examples
    --------
    >>> [c.label for c in parse_controller_choices("passive, fuzzy-hinf@paper, fuzzy-hinf")]
    ['passive', 'fuzzy-hinf@paper', 'fuzzy-hinf']
    >>> parse_controller_choices("fuzzy-hinf,fuzzy-hinf")
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: controllers = 'fuzzy-hinf,fuzzy-hinf': fuzzy-hinf is given twice ...
    """
    allowed = f"allowed: {', '.join(CONTROLLERS)}, each written {CHOICE_SYNTAX}"
    if isinstance(spec, str):
        shown, items = spec, spec.split(",")
    elif isinstance(spec, Sequence) and all(isinstance(s, (str, ControllerChoice)) for s in spec):
        items = list(spec)
        shown = ",".join(s if isinstance(s, str) else s.label for s in spec)
    else:
        raise ParameterError(f"{option} = {short_repr(spec)}: must be a comma-separated list of controllers; {allowed}")
    if not any(s.strip() if isinstance(s, str) else True for s in items):
        raise ParameterError(f"{option} = {shown!r}: names no controller; give one or more, comma-separated; {allowed}")
    out: list[ControllerChoice] = []
    for item in items:
        if isinstance(item, str) and not item.strip():
            raise ParameterError(f"{option} = {shown!r}: has an empty item; give controllers separated by single"
                                 f" commas; {allowed}")
        choice = item if isinstance(item, ControllerChoice) else parse_controller_choice(item, option, within=shown)
        if choice.label in {c.label for c in out}:
            if not choice.takes_design:  # no design to tell two of them apart: the same run twice
                raise ParameterError(f"{option} = {shown!r}: {choice.label} is given twice; {choice.name} has no"
                                     " design to choose, so a second one would be the same run: list it once")
            raise ParameterError(f"{option} = {shown!r}: {choice.label} is given twice (a label names one"
                                 f" controller); give each a label of its own, LABEL={choice.name}[@PRESET|@FILE]"
                                 f" (e.g. paper={choice.name}@paper)")
        out.append(choice)
    return tuple(out)


@dataclass(frozen=True)
class Outputs:
    """What a single run writes besides its metrics (``simulate``): the time-series file and an animation.

    Attributes
    ----------
    format : {"csv", "npz", "parquet"}
    decimate : int
        Every ``decimate``-th sample of the time series is written (>= 1, at most the run's steps).
    animate : {"gif", "mp4"} or None
    animate_exaggeration : float or None
        The animation's vertical scale (``None``: chosen from the run).
    """

    format: str = "csv"
    decimate: int = 1
    animate: str | None = None
    animate_exaggeration: float | None = None


@dataclass(frozen=True)
class Scenario:
    """Everything one run is made of, checked (build it with :func:`make_scenario` or
    :func:`suspension.studies.study.row_scenario`).

    Attributes
    ----------
    config : Config
        The run's plant (vehicle, actuator, ARC) and every controller's gains (``lqr``,
        ``backstepping``, the ``[design]`` overrides), ``research``.
    controller : ControllerChoice
    inner : str
        One of :data:`suspension.registry.INNER`.
    road : Road
        The road, at its speed.
    duration_s, dt_s : float
        Simulated time and RK4 step (s); ``duration_s`` is a whole number of steps.
    design_plant : Config or None
        The configuration whose vehicle, actuator and ARC the controller is made for (the
        module's rule); ``None``: ``config`` itself.
    outputs : Outputs
    """

    config: Config
    controller: ControllerChoice
    inner: str
    road: Road
    duration_s: float
    dt_s: float
    design_plant: Config | None = None
    outputs: Outputs = field(default_factory=Outputs)

    @property
    def n_steps(self) -> int:
        """The run's RK4 steps."""
        return int(round(self.duration_s / self.dt_s))

    @property
    def controller_config(self) -> Config:
        """The configuration the controller is built from (:func:`controller_config`)."""
        return controller_config(self.config, self.design_plant)

    @property
    def design_certified_for_plant(self) -> bool | None:
        """Whether a design controller's certificate was computed for this run's vehicle (the rule
        of the module docstring); ``None`` for a controller without an LMI design."""
        return design_certified_for_plant(self.controller.name, self.config, self.design_plant)

    def describe(self) -> dict[str, Any]:
        """The scenario as plain data, for provenance.

        Returns
        -------
        dict
            ``controller``, ``label``, ``preset``, ``design_file``, ``inner``, ``road``,
            ``duration_s``, ``dt_s``, ``design_plant`` (``"the run's plant"`` or the design
            plant's config), ``design_certified_for_plant``.
        """
        plant = "the run's plant" if self.design_plant is None else self.design_plant.to_dict()
        return {"controller": self.controller.name, "label": self.controller.label, "preset": self.controller.preset,
                "design_file": self.controller.design_path, "inner": self.inner, "road": self.road.describe(),
                "duration_s": self.duration_s, "dt_s": self.dt_s, "design_plant": plant,
                "design_certified_for_plant": self.design_certified_for_plant}

    def build_controller(self, *, cache: DesignCache | None = None,
                         on_solve: Callable[[HinfSpec], None] | None = None,
                         option_names: Mapping[str, str] | None = None) -> Any:
        """The outer controller, made for the design plant (:func:`build_controller`).

        Parameters
        ----------
        cache : DesignCache, optional
            Where a preset design is found or solved; default
            :meth:`~suspension.design.DesignCache.from_environment` (``$SUSPENSION_CACHE``), as a sweep's.
        on_solve : callable, optional
            Called with the spec before a design is solved.
        option_names : mapping, optional
            How messages name ``controller`` and ``design_path``.

        Returns
        -------
        OuterController
        """
        if cache is None and self.controller.takes_design and self.controller.design_path is None:
            from suspension.design import DesignCache

            cache = DesignCache.from_environment()
        return build_controller(self.controller, self.controller_config, cache=cache, on_solve=on_solve,
                                option_names=option_names)

    def build_inner(self) -> Any:
        """The inner loop, for the run's actuator and ARC values.

        Returns
        -------
        InnerLoop
        """
        from suspension.registry import make_inner

        return make_inner(self.inner, self.config)

    def run(self, controller: Any = None, *, cache: DesignCache | None = None,
            on_solve: Callable[[HinfSpec], None] | None = None,
            on_block: Callable[[int, int], None] | None = None) -> Results:
        """Simulate the scenario (:func:`suspension.simulation.engine.simulate`), everything recorded.

        Parameters
        ----------
        controller : outer controller, optional
            Already built (:meth:`build_controller`); default: built here.
        cache, on_solve
            Where a preset design is found or solved (see :func:`build_controller`).
        on_block : callable, optional
            Progress ``(samples done, samples in all)``.

        Returns
        -------
        Results
            One scenario, labelled with the controller's label.
        """
        from suspension.simulation.engine import simulate

        ctrl = self.build_controller(cache=cache, on_solve=on_solve) if controller is None else controller
        return simulate(self.config.vehicle, self.road, ctrl, self.build_inner(), duration_s=self.duration_s,
                        dt_s=self.dt_s, labels=[self.controller.label], on_block=on_block)


def controller_config(config: Config, design_plant: Config | None = None) -> Config:
    """The configuration a controller is built from: ``design_plant``'s vehicle, actuator and ARC
    (the module's rule) with ``config``'s controller gains (``lqr``, ``backstepping``, ``design``).

    Parameters
    ----------
    config : Config
        The run's configuration.
    design_plant : Config, optional
        The design plant; ``None``: ``config`` itself.

    Returns
    -------
    Config

    Examples
    --------
    >>> from suspension.model.params import LqrParams
    >>> run = Config(lqr=LqrParams(force_ref_n=500.0)).__class__(lqr=LqrParams(force_ref_n=500.0))
    >>> controller_config(run, Config()).lqr.force_ref_n
    500.0
    """
    if design_plant is None:
        return config
    return dataclasses.replace(design_plant, lqr=config.lqr, backstepping=config.backstepping, design=config.design)


def design_certified_for_plant(name: str, config: Config, design_plant: Config | None) -> bool | None:
    """Whether a design controller's design was certified for ``config``'s vehicle (``None``: not a
    design controller); see the module docstring.

    Parameters
    ----------
    name : str
        The controller's registry name.
    config : Config
        The run's configuration.
    design_plant : Config or None
        The design plant (``None``: ``config`` itself).

    Returns
    -------
    bool or None
        ``True`` when the run's vehicle is the design plant's, ``False`` when it is another, ``None``
        for a controller without an LMI design.

    Examples
    --------
    >>> design_certified_for_plant("fuzzy-hinf", Config(), None), design_certified_for_plant("lqr", Config(), None)
    (True, None)
    """
    if name not in DESIGN_RULES:
        return None
    return design_plant is None or design_plant.vehicle == config.vehicle


def design_of(choice: ControllerChoice, cfg: Config, *, cache: DesignCache | None = None,
              on_solve: Callable[[HinfSpec], None] | None = None,
              option_names: Mapping[str, str] | None = None) -> Design:
    """The checked design of a fuzzy-hinf/hinf choice for ``cfg``: its file (checked against
    ``cfg.vehicle``, re-certified, the controller's rule count) or its preset's from ``cache``.

    Parameters
    ----------
    choice : ControllerChoice
        A design controller.
    cfg : Config
        The design plant with the run's ``[design]`` overrides.
    cache, on_solve, option_names : see :func:`build_controller`.

    Returns
    -------
    Design

    Raises
    ------
    ParameterError
        A controller without an LMI design, and every refusal of :func:`build_controller`.

    Examples
    --------
    >>> from suspension.design import DesignCache
    >>> paper = ControllerChoice("fuzzy-hinf", preset="paper")
    >>> design_of(paper, Config(), cache=DesignCache.from_environment()).n_rules
    16
    """
    from suspension.design import load_design
    from suspension.registry import check_design_for, design_for

    if choice.design_path is None:
        return design_for(choice.name, cfg, preset=choice.preset, cache=cache, on_solve=on_solve)
    design = load_design(choice.design_path, cfg.vehicle)  # its refusals name the file
    want = DESIGN_RULES[choice.name]
    if design.n_rules != want:
        o_design, o_ctrl = _opt(option_names, "design_path"), _opt(option_names, "controller")
        other = {v: k for k, v in DESIGN_RULES.items()}.get(design.n_rules)
        hint = f"; it is a design for {o_ctrl} {other}" if other else ""
        raise ParameterError(f"{o_design} = {choice.design_path!r}: holds a {design.n_rules}-rule design;"
                             f" {o_ctrl} {choice.name} needs {want} rule{'s' if want > 1 else ''}{hint}")
    check_design_for(choice.name, cfg, design)
    return design


def build_controller(choice: ControllerChoice, cfg: Config, *, cache: DesignCache | None = None,
                     on_solve: Callable[[HinfSpec], None] | None = None,
                     option_names: Mapping[str, str] | None = None) -> Any:
    """The outer controller of ``choice`` for ``cfg`` (the design plant with the run's gains).

    A design controller's design comes from its file (checked against ``cfg.vehicle``,
    re-certified, the controller's rule count) or from its preset's design in ``cache``
    (:func:`suspension.registry.design_for`; solved once if not there, ``on_solve(spec)`` first).

    Parameters
    ----------
    choice : ControllerChoice
    cfg : Config
    cache : DesignCache, optional
        Needed for a preset design.
    on_solve : callable, optional
    option_names : mapping, optional
        How messages name ``controller`` and ``design_path`` (the CLI: its flags).

    Returns
    -------
    OuterController
        A design controller made from a file carries its path as ``design_file`` (what legends and
        provenance name; None for a preset design).

    Raises
    ------
    ParameterError
        A design file that does not parse, is not certified, has another rule count or was made
        for another vehicle; a missing cache.

    Examples
    --------
    >>> type(build_controller(ControllerChoice("lqr"), Config())).__name__
    'PDCController'
    """
    from suspension.registry import make_controller

    check_type("choice", choice, ControllerChoice, "a ControllerChoice (parse_controller_choice)")
    check_type("cfg", cfg, Config, "a suspension.model.params.Config")
    if not choice.takes_design:
        return make_controller(choice.name, cfg)
    ctrl = make_controller(choice.name, cfg, design=design_of(choice, cfg, cache=cache, on_solve=on_solve,
                                                              option_names=option_names))
    ctrl.design_file = None if choice.design_path is None else str(choice.design_path)
    return ctrl


def build_controllers(cfg: Config, choices: Sequence[ControllerChoice] | str, *,
                      design_path: str | Path | None = None, preset: str | None = None,
                      cache: DesignCache | None = None, on_solve: Callable[[HinfSpec], None] | None = None,
                      option_names: Mapping[str, str] | None = None) -> dict[str, Any]:
    """Each controller of a list, by label, built once; every design file loaded before any preset design is solved.

    ``design_path`` and ``preset`` (a command's ``--design``/``--preset``) apply to the design
    controllers written without ``@``: the file to the one whose rule count it holds (16:
    ``fuzzy-hinf``, 1: ``hinf``), the preset to the others. Either with no such controller listed
    is refused, as both together are.

    Parameters
    ----------
    cfg : Config
        The design plant with the run's gains (:func:`controller_config`).
    choices : sequence of ControllerChoice, or a list as text (:func:`parse_controller_choices`)
    design_path, preset : optional
    cache, on_solve : see :func:`build_controller`.
    option_names : mapping, optional
        How messages name ``controllers``, ``design_path``, ``preset``.

    Returns
    -------
    dict of str to controller
        Label -> outer controller, in the order given.

    Raises
    ------
    ParameterError

    Examples
    --------
    >>> {k: type(v).__name__ for k, v in build_controllers(Config(), "passive,lqr").items()}
    {'passive': 'PassiveController', 'lqr': 'PDCController'}
    """
    o_ctrl, o_design, o_preset = (_opt(option_names, k) for k in ("controllers", "design_path", "preset"))
    choices = parse_controller_choices(choices, o_ctrl)
    if design_path is not None and preset is not None:
        raise ParameterError(f"{o_preset} = {preset!r} with {o_design} = {str(design_path)!r}: a design file carries"
                             " its own preset; give one or the other")
    plain = [c for c in choices if c.takes_design and c.preset is None and c.design_path is None]
    only = f"only {' and '.join(DESIGN_RULES)} do"
    listed = ",".join(c.label for c in choices)
    for option, value in ((o_design, design_path), (o_preset, preset)):
        if value is not None and not plain:
            why = "take no LMI design" if not any(c.takes_design for c in choices) else "name their own design (@)"
            raise ParameterError(f"{option} = {str(value)!r}: {o_ctrl} {listed} {why}; it applies to fuzzy-hinf or hinf"
                                 f" written without @ ({only})")
    resolved = list(choices)
    if design_path is not None:
        from suspension.design import load_design

        design = load_design(design_path, cfg.vehicle)
        target = {v: k for k, v in DESIGN_RULES.items()}.get(design.n_rules)
        hit = [i for i, c in enumerate(resolved) if c in plain and c.name == target]
        if not hit:
            names = ", ".join(c.label for c in plain)
            need = f" (a design for {target})" if target else ""
            bare = " without @" if len(plain) < sum(c.takes_design for c in choices) else ""
            raise ParameterError(f"{o_design} = {str(design_path)!r}: holds a {design.n_rules}-rule design{need}, and"
                                 f" {o_ctrl} does not list {target or 'a controller of that rule count'}{bare};"
                                 f" {o_ctrl} lists {names}")
        for i in hit:
            resolved[i] = dataclasses.replace(resolved[i], design_path=str(design_path), label=resolved[i].label)
    if preset is not None:
        resolved = [dataclasses.replace(c, preset=preset, label=c.label) if c in plain and c.design_path is None
                    else c for c in resolved]
    # files first: a file that does not parse is refused before any preset design is solved
    order = sorted(range(len(resolved)), key=lambda i: resolved[i].design_path is None)
    built: dict[int, Any] = {}
    for i in order:
        built[i] = build_controller(resolved[i], cfg, cache=cache, on_solve=on_solve,
                                    option_names={"controller": o_ctrl})
    return {resolved[i].label: built[i] for i in range(len(resolved))}


def make_scenario(config: Config, *, controller: str | ControllerChoice = "passive", inner: str = "ideal",
                  road: str | Road, speed_mps: float | None = None, seed: int | None = None,
                  duration_s: float = 3.0, dt_s: float = 1e-3, design_plant: Config | None = None,
                  outputs: Outputs | None = None, option_names: Mapping[str, str] | None = None) -> Scenario:
    """The one builder of a :class:`Scenario`: every field checked, before any design or run.

    Parameters
    ----------
    config : Config
        The run's configuration (a ``[design]`` table is checked against every preset's spec).
    controller : str or ControllerChoice
        A name, or a choice (:func:`parse_controller_choice` reads ``[LABEL=]NAME[@PRESET|@FILE]``).
    inner : str
    road : str or Road
        A road spec (:func:`suspension.model.road.parse_road`: ``mild``, ``iso8608:C``,
        ``bump:height_m=0.05``, a CSV file) or a Road.
    speed_mps, seed : optional
        The road's speed (default its own) and a random road's seed (default 0; refused for any
        other road).
    duration_s, dt_s : float
        Simulated time and RK4 step (s); ``dt_s <= 0.004`` (the ISO 2631-1 weighting) and within
        RK4's stability limit for the car and inner loop.
    design_plant : Config, optional
        The design plant when it is not ``config`` (a sweep row's base).
    outputs : Outputs, optional
    option_names : mapping, optional
        How messages name the fields (the CLI: ``--dt``, ``--road`` ...).

    Returns
    -------
    Scenario

    Raises
    ------
    ParameterError
        The first bad field, named as ``option_names`` says, with its value and what is allowed.

    Examples
    --------
    >>> make_scenario(Config(), road="mild", dt_s=0.01)
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: dt_s = 0.01: the ISO 2631-1 comfort weighting ...
    """
    from suspension.model.road import Road, parse_road
    from suspension.registry import make_inner
    from suspension.simulation.engine import validate_batch
    from suspension.simulation.metrics import check_sample_rate
    from suspension.validation import check_whole_steps

    check_type("config", config, Config, "a suspension.model.params.Config")
    o = {k: _opt(option_names, k) for k in _OPTIONS}
    choice = controller if isinstance(controller, ControllerChoice) else parse_controller_choice(controller,
                                                                                                 o["controller"])
    if inner not in INNER:
        raise ParameterError(f"{o['inner']} = {short_repr(inner)}: unknown; allowed: {', '.join(INNER)}")
    check_sample_rate(dt_s, o["dt_s"])
    n_steps = check_whole_steps(duration_s, dt_s, duration_name=o["duration_s"], dt_name=o["dt_s"])
    from suspension.simulation.engine import MAX_STEPS

    if n_steps > MAX_STEPS:  # said here in the caller's names; the engine says it in its own
        raise ParameterError(f"{o['duration_s']} = {duration_s!r} s at {o['dt_s']} = {dt_s!r} s: {n_steps:.3g} steps,"
                             f" above the limit of {MAX_STEPS:.0e}; shorten {o['duration_s']} or raise {o['dt_s']}")
    out = Outputs() if outputs is None else outputs
    _check_outputs(out, duration_s, dt_s, n_steps, o)
    if design_plant is not None:
        check_type("design_plant", design_plant, Config, "a suspension.model.params.Config")
    if config.design and choice.takes_design and choice.design_path is None:  # on the spec it will be applied to
        _check_overrides(controller_config(config, design_plant), choice.preset)
    if isinstance(road, Road):
        if speed_mps is not None or seed is not None:
            raise ParameterError(f"{o['speed_mps']}/{o['seed']}: apply to a road spec; a Road carries its own")
        the_road = road
    else:
        if not isinstance(road, str):
            raise ParameterError(f"{o['road']} = {short_repr(road)}: must be a road spec or a Road")
        if seed is not None and not road.strip().startswith("iso8608"):
            raise ParameterError(f"{o['seed']} = {seed}: applies to a random road (iso8608:...) only, not"
                                 f" {o['road']} {road}")
        try:
            the_road = parse_road(road, speed_mps=speed_mps, seed=0 if seed is None else seed, duration_s=duration_s,
                                  allow_implausible=config.research.allow_implausible)
        except ParameterError as exc:  # a value given on its own (--speed, --seed) is named as the caller names it
            text = str(exc)
            for key, value in (("speed_mps", speed_mps), ("seed", seed)):
                if value is not None and text.startswith(f"road.{key} = "):
                    raise ParameterError(o[key] + text[len(f"road.{key}"):]) from None
            raise
    # the road over the whole run and RK4's step limit for this car and inner loop, as the engine checks them
    validate_batch(config.vehicle, the_road, make_inner(inner, config), duration_s=duration_s, dt_s=dt_s)
    return Scenario(config, choice, inner, the_road, float(duration_s), float(dt_s), design_plant, out)


@functools.lru_cache(maxsize=256)
def _check_overrides(cfg: Config, preset: str | None) -> None:
    """The ``[design]`` overrides on the preset's spec for the design plant, once per distinct pair
    (a study's rows share them; each check builds a spec, ~0.1 s)."""
    from suspension.design.overrides import check_overrides

    check_overrides(cfg, preset)


def _check_outputs(out: Outputs, duration_s: float, dt_s: float, n_steps: int, o: Mapping[str, str]) -> None:
    from suspension.simulation.results import check_timeseries_format
    from suspension.validation import check_number

    check_type("outputs", out, Outputs, "a suspension.scenario.Outputs")
    check_timeseries_format(out.format, o["format"])
    check_number(o["decimate"], out.decimate, lo=1.0, strict=False, integer=True)
    if out.decimate > n_steps:
        raise ParameterError(f"{o['decimate']} = {out.decimate}: above the run's {n_steps} steps ({o['duration_s']}"
                             f" {duration_s:g} s at {o['dt_s']} {dt_s:g} s), so the time series would keep only"
                             f" t = 0; must be <= {n_steps}")
    if out.animate is not None:
        from suspension.analysis.animation import MAX_EXAGGERATION, check_animation_format, check_animation_length

        check_animation_format(out.animate, o["animate"])
        check_animation_length(duration_s)  # a request of hours of drawing is refused, not started
        if out.animate_exaggeration is not None:
            check_number(o["animate_exaggeration"], out.animate_exaggeration, lo=0.0, hi=MAX_EXAGGERATION)
    elif out.animate_exaggeration is not None:
        raise ParameterError(f"{o['animate_exaggeration']} = {out.animate_exaggeration}: applies with"
                             f" {o['animate']} only")

