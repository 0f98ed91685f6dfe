"""Study files: a grid or a seeded Monte Carlo over vehicle, actuator and road parameters and the
controller / inner loop, expanded into validated scenarios.

A study is TOML::

    [study]
    name = "bump-height"
    kind = "grid"            # or "montecarlo"
    samples = 200            # montecarlo only
    seed = 1                 # montecarlo only: the draws are reproducible
    duration_s = 3.0
    dt_s = 0.001
    chunk_size = 64          # scenarios per chunk (a chunk is the unit of work, resume and retry)

    [parameters]
    # a scalar is fixed; a list is a grid axis (montecarlo: a uniform choice);
    # a table {uniform = [lo, hi]}, {normal = [mean, sd]} or {choice = [...]} is a Monte Carlo draw
    controller = ["passive", "fuzzy-hinf"]
    inner = "arc"
    "road.kind" = "bump"              # bump | sine | step | iso8608 | mild | malevolent
    "road.height_m" = [0.02, 0.05, 0.08, 0.12]
    "road.speed_mps" = 10.0
    "vehicle.sprung_mass_kg" = {uniform = [1200, 1500]}
    "actuator.theta" = 3.79e11

Names are ``controller``, ``inner``, ``road.<field>`` (``kind`` and the fields of that road kind,
``seed`` for ISO 8608), ``vehicle.``/``actuator.``/``arc.<field>`` of :mod:`suspension.model.params`,
the controllers' gains ``lqr.<field>`` and ``backstepping.<field>``, and the design of
``fuzzy-hinf``/``hinf``: ``preset`` (one of :data:`suspension.design.presets.PRESETS`, default
``balanced``), ``design`` (a design file from ``suspension design``, relative to the folder the
sweep runs in; a preset or a file, not both) and ``design.<field>`` / ``design.membership.<field>``
(the ``[design]`` spec overrides of a config). ``preset``, ``design`` and ``design.*`` apply to the
fuzzy-hinf and hinf rows (a study whose controllers take no LMI design refuses them), ``lqr.*`` to
lqr rows and ``backstepping.*`` to backstepping rows (likewise refused by a study with no such row);
every row carries its columns. A dotted name
may also be written as a TOML table (``[parameters.lqr]`` with ``force_ref_n = [500, 2000]``).

Parameters that vary together are **zipped**: one name joining several with ``+``, whose value
is a list of lists, one value per name in each::

    "vehicle.spring_front_npm+vehicle.damper_front_nspm" = [[30000, 2500], [40000, 3200]]

is one grid axis of two points (a Monte Carlo study draws one of the pairs); each inner list must
hold exactly as many values as the name joins.

Every value must lie in its plausible range (``PLAUSIBLE`` of :mod:`suspension.model.params`); a
study of values beyond it says so deliberately with a ``[research]`` table,
``allow_implausible = true``, and every row of its results then carries
``in.research.allow_implausible``. ``duration_s`` is a whole number of steps ``dt_s``.

The base and the design plant (:mod:`suspension.scenario`'s rule): a study's scenarios start from
a base configuration (``sweep --config FILE``: its vehicle, actuator, arc, lqr, backstepping and
design tables; default the defaults) with the row's values over it. Controllers are made once for
the **design plant**, the base with the study's fixed (not swept) vehicle/actuator/arc values: a
swept vehicle parameter changes the plant, not the controller, as a real car's would, and the
row's ``design_certified_for_plant`` column says whether a fuzzy-hinf/hinf design's certificate
was computed for that row's vehicle (``true``) or the row runs it on another car (``false``);
empty for the controllers without an LMI design. A design file must be made for the design plant.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from suspension.design.presets import PRESETS
from suspension.exceptions import ParameterError, ParameterTypeError
from suspension.model.params import (
    ActuatorParams,
    ArcParams,
    BacksteppingParams,
    Config,
    DesignOverrides,
    LqrParams,
    ResearchParams,
    VehicleParams,
    read_toml,
)
from suspension.registry import CONTROLLERS, DESIGN_RULES  # the names are defined once, in the registry
from suspension.registry import INNER as INNERS
from suspension.validation import check_callable, check_number, check_type, check_whole_steps, short_repr

__all__ = ["Study", "load_study", "parse_study", "make_road", "split_config", "scenario_config", "row_scenario",
           "design_plant", "controller_key", "controller_choice", "MAX_SCENARIOS", "MAX_STEPS", "ZIP_SEPARATOR"]

ROAD_KINDS = {"bump": ("height_m", "length_m", "speed_mps", "start_m", "side"),
              "sine": ("amplitude_m", "wavelength_m", "speed_mps", "side"),
              "step": ("height_m", "start_m", "length_m", "ramp_m", "speed_mps", "side"),
              "iso8608": ("road_class", "speed_mps", "seed", "length_m", "dx_m", "n_min", "n_max", "ramp_m"),
              "mild": ("speed_mps",), "malevolent": ("speed_mps",)}
_SECTIONS = {"vehicle": VehicleParams, "actuator": ActuatorParams, "arc": ArcParams}
#: The controllers' gains a study may set: a section, and the controller whose rows use it.
_GAINS = {"lqr": (LqrParams, "lqr"), "backstepping": (BacksteppingParams, "backstepping")}
#: The names of a study's parameters that vary together join with this: ``"a+b" = [[a1, b1], [a2, b2]]``.
ZIP_SEPARATOR = "+"
_DESIGN_KEYS = ("preset", "design")
#: A scenario of a study with ``[research] allow_implausible = true`` carries this key (True): its
#: records accept values outside their plausible range, and its results row says so.
RESEARCH_KEY = "research.allow_implausible"
MAX_SCENARIOS = 1_000_000  # a study's scenarios are expanded in memory, one dict each
MAX_STEPS = 10 ** 8  # steps per scenario: 28 simulated hours at 1 kHz
_BYTES_PER_ENTRY = 100  # a dict entry with its key and a boxed value, roughly
PROGRESS_EVERY = 1000  # scenarios checked between progress calls
_SEEN_MAX = 100_000  # distinct scenarios remembered to check each once
_BYTES_PER_STEP = 60 * 8  # the numpy engine records about 60 float64 signals per step and scenario
_STUDY_KEYS = {"name": str, "kind": str, "samples": int, "seed": int, "duration_s": float, "dt_s": float,
               "chunk_size": int}


@dataclass(frozen=True)
class Study:
    """An expanded, validated study (made by :func:`parse_study` / :func:`load_study`).

    Attributes
    ----------
    name, kind : str
        The study's name and ``"grid"`` or ``"montecarlo"``.
    duration_s, dt_s : float
        Simulated time and RK4 step of every scenario (s).
    chunk_size : int
        Scenarios per chunk (the unit of work, resume and retry).
    scenarios : tuple of dict
        One flat dict of every parameter per scenario (``controller``, ``inner``, ``road.<field>``, ...).
    swept : tuple of str
        The names that vary between scenarios (each name of a zipped axis).
    source : dict
        The study as written (its hash marks an output folder as this study's).
    base : Config or None
        The configuration the scenarios start from (``sweep --config``); ``None``: the defaults.

    Examples
    --------
    >>> s = parse_study({"parameters": {"road.height_m": [0.02, 0.05, 0.08]}, "study": {"chunk_size": 2}})
    >>> len(s.scenarios), s.n_chunks, [i for i, _ in s.chunk(1)]
    (3, 2, [2])
    """

    name: str
    kind: str
    duration_s: float
    dt_s: float
    chunk_size: int
    scenarios: tuple[dict[str, Any], ...]  # one flat dict of every parameter per scenario
    swept: tuple[str, ...]  # names that vary
    source: dict[str, Any]
    base: Config | None = None

    @property
    def n_chunks(self) -> int:
        """The number of chunks (the last may hold fewer than ``chunk_size`` scenarios)."""
        return math.ceil(len(self.scenarios) / self.chunk_size)

    def chunk(self, k: int) -> list[tuple[int, dict[str, Any]]]:
        """``(scenario index, scenario)`` of chunk ``k``, in order.

        Parameters
        ----------
        k : int
            The chunk, ``0 <= k < n_chunks``.

        Returns
        -------
        list of tuple of (int, dict)
            At most ``chunk_size`` scenarios, each with its index in :attr:`scenarios`.
        """
        lo = k * self.chunk_size
        return list(enumerate(self.scenarios[lo:lo + self.chunk_size], start=lo))


def load_study(path: str | Path, progress: Callable[[int, int], None] | None = None, *,
               base: Config | None = None) -> Study:
    """Read, expand and validate a study file (TOML; see the module docstring).

    Parameters
    ----------
    path : str or Path
        The study file.
    progress : callable, optional
        ``progress(done, total)`` while the scenarios are checked (see :func:`parse_study`).
    base : Config, optional
        The configuration the scenarios start from (``sweep --config``).

    Returns
    -------
    Study

    Raises
    ------
    ParameterError
        A file that cannot be read or is not TOML, or any refusal of :func:`parse_study`.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "s.toml"
    >>> _ = p.write_text('[parameters]\\n"road.height_m" = [0.02, 0.05]\\ncontroller = ["passive", "lqr"]\\n')
    >>> s = load_study(p)
    >>> s.kind, len(s.scenarios), sorted(s.swept)
    ('grid', 4, ['controller', 'road.height_m'])
    """
    return parse_study(read_toml(path, "study"), progress=progress, base=base)


def _num(entry: str, v: Any, kind: type = float, lo: float | None = None, strict: bool = True,
         hi: float | None = None) -> Any:
    x = check_number(f"study: {entry}", v, lo=lo, strict=strict, hi=hi, integer=kind is int, whole=True)
    if kind is int:  # an int as written (a float would round a large seed), 3.0 as 3
        return int(v) if isinstance(v, int) else int(x)
    return x


#: The largest seed a study takes: numpy's generators take any, but a seed is written, read back and
#: compared, and 2^63 - 1 is the largest every JSON and parquet reader keeps exactly.
MAX_SEED = 2 ** 63 - 1


def parse_study(data: dict[str, Any], progress: Callable[[int, int], None] | None = None, *,
                base: Config | None = None) -> Study:
    """Expand and validate a study (the dict of a study file); see the module docstring.

    Everything that can be refused is refused here, before any scenario runs or any file is
    written: shapes and names, every scenario's parameters and road, the step (the ISO 2631-1
    weighting needs >= 250 Hz), the steps per scenario (:data:`MAX_STEPS`) and the number of
    scenarios (:data:`MAX_SCENARIOS`, computed before expanding).

    Parameters
    ----------
    data : dict
        The tables ``study`` (optional) and ``parameters`` of a study file.
    progress : callable, optional
        Called as ``progress(done, total)`` every :data:`PROGRESS_EVERY` scenarios checked and at
        the end (about 1 ms a scenario: a study of 10^6 takes minutes).
    base : Config, optional
        The configuration the scenarios start from (``sweep --config``; default the defaults).

    Returns
    -------
    Study

    Raises
    ------
    ParameterError
        One line naming the entry, its value and what is allowed.

    Examples
    --------
    >>> mc = {"study": {"kind": "montecarlo", "samples": 5, "seed": 1},
    ...       "parameters": {"vehicle.sprung_mass_kg": {"uniform": [1200, 1500]}, "road.height_m": 0.05}}
    >>> s = parse_study(mc)
    >>> len(s.scenarios), s.swept, s.scenarios == parse_study(mc).scenarios  # seeded: reproducible
    (5, ('vehicle.sprung_mass_kg',), True)
    >>> parse_study({"study": {"dt_s": 0.01}, "parameters": {"road.height_m": 0.05}})
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: study: study.dt_s = 0.01: the ISO 2631-1 comfort weighting ...
    """
    from suspension.simulation.metrics import check_sample_rate

    if not isinstance(data, dict):
        raise ParameterError(f"study: must be a TOML table with [study] and [parameters], got {data!r}")
    if progress is not None:
        check_callable("progress", progress, "a callable (done, total) -> None")
    if base is not None and not isinstance(base, Config):
        raise ParameterTypeError(f"base = {short_repr(base)}: must be a suspension.model.params.Config")
    unknown = sorted(set(map(str, data)) - {"study", "parameters", "research"})
    if unknown:
        raise ParameterError(f"study: [{unknown[0]}]: unknown table; allowed: [study], [parameters], [research]")
    try:
        research = ResearchParams.from_dict(data.get("research", {}))
    except ParameterError as exc:
        raise ParameterError(f"study: {exc}") from None
    head = data.get("study", {})
    if not isinstance(head, dict):
        raise ParameterError(f"study: study = {head!r}: must be a table ([study] with name, kind, ...)")
    for k in head:
        if k not in _STUDY_KEYS:
            raise ParameterError(f"study: study.{k}: unknown key; allowed: {', '.join(_STUDY_KEYS)}")
    kind = head.get("kind", "grid")
    if kind not in ("grid", "montecarlo"):
        raise ParameterError(f"study: study.kind = {kind!r}: must be 'grid' or 'montecarlo'")
    name = head.get("name", "study")
    if not isinstance(name, str):
        raise ParameterError(f"study: study.name = {name!r}: must be a string")
    duration = _num("study.duration_s", head.get("duration_s", 3.0), lo=0.0)
    dt = _num("study.dt_s", head.get("dt_s", 1e-3), lo=0.0)
    chunk = _num("study.chunk_size", head.get("chunk_size", 64), int, lo=1.0, strict=False, hi=MAX_SCENARIOS)
    check_sample_rate(dt, "study: study.dt_s")
    if dt > duration:
        raise ParameterError(f"study: study.dt_s = {dt!r}: must not exceed study.duration_s = {duration!r}")
    steps = duration / dt
    if steps <= MAX_STEPS:  # the run must end at the time asked (beyond the limit: the message below)
        try:
            check_whole_steps(duration, dt, duration_name="study.duration_s", dt_name="study.dt_s")
        except ParameterError as exc:
            raise ParameterError(f"study: {exc}") from None
    if steps > MAX_STEPS:
        raise ParameterError(
            f"study: study.duration_s / study.dt_s = {duration!r} / {dt!r} = {steps:.3g} steps per scenario:"
            f" the limit is {MAX_STEPS:.0e} (a recorded run of that length would need about"
            f" {_gb(steps * _BYTES_PER_STEP)} per scenario)")
    params = data.get("parameters", {})
    if not isinstance(params, dict):
        raise ParameterError(f"study: parameters = {params!r}: must be a table ([parameters])")
    if not params:
        raise ParameterError("study: [parameters] is missing or empty")
    params = _flatten(params)
    axes: dict[str, list] = {}
    draws: dict[str, tuple[str, list]] = {}
    fixed: dict[str, Any] = {}
    zipped: dict[str, tuple[str, ...]] = {}  # a zipped axis' key -> the names it joins
    for name_, v in params.items():
        if ZIP_SEPARATOR in name_:
            zipped[name_] = _zip_axis(name_, v, params)
            axes[name_] = v
            continue
        _check_name(name_, params)
        if isinstance(v, list):
            if not v:
                raise ParameterError(f"study: {name_} = []: an empty range; give at least one value")
            for x in v:
                _scalar(name_, x)
            axes[name_] = v
        elif isinstance(v, dict):
            if len(v) != 1 or next(iter(v)) not in ("uniform", "normal", "choice"):
                raise ParameterError(f"study: {name_} = {v!r}: a draw is {{uniform = [lo, hi]}},"
                                     " {normal = [mean, sd]} or {choice = [...]}")
            dist, args = next(iter(v.items()))
            if kind != "montecarlo":
                raise ParameterError(f"study: {name_}: a {dist} draw needs study.kind = 'montecarlo'")
            if not isinstance(args, list):
                raise ParameterError(f"study: {name_}.{dist} = {args!r}: must be a list")
            if not args:
                raise ParameterError(f"study: {name_}.{dist} = {args!r}: an empty range")
            if dist in ("uniform", "normal"):
                if len(args) != 2:
                    raise ParameterError(f"study: {name_}.{dist} = {args!r}: needs two numbers")
                a, b = (_num(f"{name_}.{dist}", x) for x in args)
                if dist == "uniform" and not a < b:
                    raise ParameterError(f"study: {name_}.uniform = {args!r}: an empty range (needs lo < hi)")
                if dist == "normal" and not b > 0:
                    raise ParameterError(f"study: {name_}.normal = {args!r}: the sd must be > 0")
                # a draw is lo + (hi - lo) u, or mean + sd z with |z| up to ~10: each must stay a float
                reach = (b - a) if dist == "uniform" else abs(a) + 10.0 * b
                if not math.isfinite(reach):
                    raise ParameterError(f"study: {name_}.{dist} = {short_repr(args)}: its draws would overflow a"
                                         f" float ({'hi - lo' if dist == 'uniform' else '|mean| + 10 sd'} is beyond"
                                         " 1.8e308); give a range of the parameter's plausible values")
            else:
                for x in args:
                    _scalar(f"{name_}.choice", x)
            draws[name_] = (dist, args)
        else:
            fixed[name_] = _scalar(name_, v)
    # The size before expanding: a product of axis lengths is cheap, the list it describes may not be.
    if kind == "grid":
        n_total = math.prod(len(v) for v in axes.values())
        what = " x ".join(f"{len(v)} ({k})" for k, v in axes.items()) or "1"
    else:
        n_total = _num("study.samples", head.get("samples", 0), int, lo=0.0)
        what = "study.samples"
    if n_total > MAX_SCENARIOS:
        need = _gb(n_total * (len(params) + 3) * _BYTES_PER_ENTRY)
        raise ParameterError(f"study: {what} = {n_total:.4g} scenarios: the limit is {MAX_SCENARIOS:,};"
                             f" expanding them would need about {need} of memory before the first run."
                             " Split it into smaller studies")
    scenarios: list[dict[str, Any]] = []
    if kind == "grid":
        if "samples" in head or "seed" in head:
            raise ParameterError("study: study.samples and study.seed are for kind = 'montecarlo'")
        names = list(axes)
        for combo in itertools.product(*(axes[n] for n in names)):
            scenarios.append({**fixed, **_unzip(dict(zip(names, combo, strict=True)), zipped)})
        swept = tuple(m for n in names for m in zipped.get(n, (n,)))
    else:
        samples = _num("study.samples", head.get("samples", 0), int, lo=0.0)
        seed = _num("study.seed", head.get("seed", 0), int, lo=0.0, strict=False, hi=MAX_SEED)
        rng = np.random.default_rng(seed)
        cols: dict[str, list] = {}
        for key in sorted(set(axes) | set(draws)):  # sorted: the draws do not depend on file order
            if key in axes:
                idx = rng.integers(0, len(axes[key]), samples)
                cols[key] = [axes[key][i] for i in idx]
            else:
                dist, args = draws[key]
                if dist == "uniform":
                    cols[key] = rng.uniform(args[0], args[1], samples).tolist()
                elif dist == "normal":
                    cols[key] = rng.normal(args[0], args[1], samples).tolist()
                else:
                    idx = rng.integers(0, len(args), samples)
                    cols[key] = [args[i] for i in idx]
        for k in range(samples):
            scenarios.append({**fixed, **_unzip({n: cols[n][k] for n in cols}, zipped)})
        swept = tuple(sorted(m for n in cols for m in zipped.get(n, (n,))))
    if research.allow_implausible:  # every scenario carries the switch (and its results row says so)
        scenarios = [{**s, RESEARCH_KEY: True} for s in scenarios]
    scenarios = [_defaults(s) for s in scenarios]
    study = Study(name, kind, duration, dt, chunk, tuple(scenarios), swept, data, base)
    _check_designs(study)
    plant = design_plant(study)
    seen: set[str] = set()  # scenarios that differ only in the controller are checked once
    n = len(scenarios)
    for i, s in enumerate(scenarios):
        key = repr(sorted((k, repr(v)) for k, v in s.items() if k != "controller"))
        if s["controller"] not in CONTROLLERS or key not in seen:
            _validate(i, s, study, plant)
            if len(seen) < _SEEN_MAX:
                seen.add(key)
        if progress is not None and ((i + 1) % PROGRESS_EVERY == 0 or i + 1 == n):
            progress(i + 1, n)
    return study


def _gb(n_bytes: float) -> str:
    gb = n_bytes / 1e9
    return f"{gb:,.0f} GB" if gb >= 10 else f"{gb:.2g} GB"


def _scalar(entry: str, v: Any) -> Any:
    """A parameter value is a string, a number or a boolean (TOML dates, tables, nested lists are not)."""
    if isinstance(v, bool) or isinstance(v, str):
        return v
    if isinstance(v, (int, float)):
        check_number(f"study: {entry}", v, whole=True)
        return v  # an int stays an int (a sample count, a seed)
    raise ParameterError(f"study: {entry} = {v!r}: must be a string, a number or true/false")


def _check_name(name: str, params: dict) -> None:
    if name in ("controller", "inner", *_DESIGN_KEYS):
        return
    section, _, field = name.partition(".")
    if section == "design":
        _check_design_key(name)
        return
    if section in _GAINS:
        allowed = {f.name for f in dataclasses.fields(_GAINS[section][0])}
        if field not in allowed:
            raise ParameterError(f"study: {name}: unknown parameter; {section} has {', '.join(sorted(allowed))}")
        return
    if section in _SECTIONS:
        allowed = {f.name for f in dataclasses.fields(_SECTIONS[section])}
        if field not in allowed:
            raise ParameterError(f"study: {name}: unknown parameter; {section} has {', '.join(sorted(allowed))}")
        return
    if section == "road":
        fields = {"kind"} | {f for fs in ROAD_KINDS.values() for f in fs}
        if field not in fields:
            raise ParameterError(f"study: {name}: unknown road parameter; allowed: {', '.join(sorted(fields))}")
        return
    raise ParameterError(f"study: {name}: unknown parameter; names are controller, inner, preset, design,"
                         " road.<field>, vehicle.<field>, actuator.<field>, arc.<field>, lqr.<field>,"
                         " backstepping.<field>, design.<field>, design.membership.<field>, and names joined"
                         f" with {ZIP_SEPARATOR!r} (zipped)")


def _defaults(s: dict[str, Any]) -> dict[str, Any]:
    return {"controller": "passive", "inner": "ideal", "road.kind": "bump", **s}


def split_config(s: dict[str, Any], base: Config | None = None) -> tuple[Config, dict[str, Any]]:
    """The Config and the road fields of a flat scenario dict.

    Parameters
    ----------
    s : dict
        A scenario of :attr:`Study.scenarios` (``vehicle.``/``actuator.``/``arc.``/``lqr.``/
        ``backstepping.``/``design.``/``road.<field>``; other keys such as ``controller`` are left out).
    base : Config, optional
        The configuration the scenario's values go over (:attr:`Study.base`); default the defaults.

    Returns
    -------
    (Config, dict)
        The configuration (``base``, or the defaults, for what ``s`` does not set) and the road's
        fields without the ``road.`` prefix.

    Raises
    ------
    ParameterError
        A parameter value the configuration refuses.

    Examples
    --------
    >>> cfg, road = split_config({"controller": "lqr", "vehicle.sprung_mass_kg": 1400.0, "road.height_m": 0.05})
    >>> cfg.vehicle.sprung_mass_kg, road
    (1400.0, {'height_m': 0.05})
    >>> split_config({"lqr.force_ref_n": 500.0, "design.kappa": 2e-4})[0].lqr.force_ref_n
    500.0
    """
    if not isinstance(s, dict):
        raise ParameterTypeError(f"scenario = {short_repr(s)}: must be a dict of parameters (a Study's scenario)")
    if base is not None and not isinstance(base, Config):
        raise ParameterTypeError(f"base = {short_repr(base)}: must be a suspension.model.params.Config")
    parts: dict[str, dict[str, Any]] = {"vehicle": {}, "actuator": {}, "arc": {}, "lqr": {}, "backstepping": {}}
    design: dict[str, Any] = {}
    road: dict[str, Any] = {}
    allow = s.get(RESEARCH_KEY, False) is True or (base is not None and base.research.allow_implausible)
    for k, v in s.items():
        sec, _, f = str(k).partition(".")
        if sec in parts:
            parts[sec][f] = v
        elif sec == "road":
            road[f] = v
        elif sec == "design" and f:
            head, _, sub = f.partition(".")
            if sub:
                design.setdefault(head, {})[sub] = v
            else:
                design[f] = v
    records = {**_SECTIONS, **{k: c for k, (c, _) in _GAINS.items()}}

    def section(sec: str) -> Any:
        if not parts[sec] and (base is None or base.research.allow_implausible == allow):
            return _default_record(sec) if base is None else getattr(base, sec)  # untouched, not rebuilt
        given = parts[sec] if base is None else {**getattr(base, sec).to_dict(), **parts[sec]}
        return records[sec].from_dict(given, allow_implausible=allow)

    overrides = DesignOverrides() if base is None else base.design
    if design:
        merged = overrides.to_dict()
        for k, v in design.items():
            merged[k] = {**merged.get(k, {}), **v} if isinstance(v, dict) else v
        overrides = DesignOverrides.from_dict(merged)
    cfg = Config(*(section(sec) for sec in ("vehicle", "actuator", "arc")), lqr=section("lqr"),
                 backstepping=section("backstepping"), design=overrides, research=ResearchParams(allow))
    if allow:  # the road's numbers too
        road["allow_implausible"] = True
    return cfg, road


@functools.cache
def _default_record(sec: str) -> Any:
    """The default record of a section (frozen: one instance serves every scenario that sets none of it)."""
    return {**_SECTIONS, **{k: c for k, (c, _) in _GAINS.items()}}[sec]()


def design_plant(study: Study) -> Config:
    """The configuration every controller of ``study`` is made for (:mod:`suspension.scenario`'s rule):
    :attr:`Study.base` with the study's fixed (not swept) vehicle, actuator and ARC values.

    Parameters
    ----------
    study : Study

    Returns
    -------
    Config

    Examples
    --------
    >>> s = parse_study({"parameters": {"vehicle.sprung_mass_kg": [1300.0, 1500.0], "arc.eta": 0.5,
    ...                                 "road.height_m": 0.02}})
    >>> p = design_plant(s)
    >>> p.vehicle.sprung_mass_kg == VehicleParams().sprung_mass_kg, p.arc.eta
    (True, 0.5)
    """
    check_type("study", study, Study, "a parsed Study (load_study, parse_study)")
    fixed = {k: v for k, v in study.scenarios[0].items()
             if k not in study.swept and k.partition(".")[0] in ("vehicle", "actuator", "arc", "research")}
    return split_config(fixed, study.base)[0]


def controller_choice(s: dict[str, Any]) -> Any:
    """The :class:`~suspension.scenario.ControllerChoice` of a row: its ``preset``/``design`` for a design
    controller (the other controllers' rows carry those columns but do not use them).

    Parameters
    ----------
    s : dict
        A scenario of :attr:`Study.scenarios`.

    Returns
    -------
    ControllerChoice

    Examples
    --------
    >>> controller_choice({"controller": "fuzzy-hinf", "preset": "paper"}).label
    'fuzzy-hinf@paper'
    >>> controller_choice({"controller": "lqr", "preset": "paper"}).label
    'lqr'
    """
    from suspension.scenario import ControllerChoice

    name = s["controller"]
    if name not in DESIGN_RULES:
        return ControllerChoice(name)
    return ControllerChoice(name, preset=s.get("preset"), design_path=s.get("design"))


def controller_key(s: dict[str, Any]) -> str:
    """Which controller object a row runs: its name and the row's values that controller is made from.

    Rows with the same key run one controller object, built once (``lqr`` with the row's
    ``lqr.*``, ``backstepping`` with its ``backstepping.*``, ``fuzzy-hinf``/``hinf`` with its
    ``preset``, ``design`` and ``design.*``); a row that sets none of them: the name alone.

    Parameters
    ----------
    s : dict
        A scenario of :attr:`Study.scenarios`.

    Returns
    -------
    str

    Examples
    --------
    >>> controller_key({"controller": "lqr", "lqr.force_ref_n": 500.0, "preset": "paper"})
    'lqr {"lqr.force_ref_n": 500.0}'
    >>> controller_key({"controller": "passive", "lqr.force_ref_n": 500.0})
    'passive'
    """
    name = s["controller"]
    if name in DESIGN_RULES:
        own = {k: v for k, v in s.items() if k in _DESIGN_KEYS or k.startswith("design.")}
    elif name in _GAINS:
        own = {k: v for k, v in s.items() if k.startswith(name + ".")}
    else:
        own = {}
    return name if not own else f"{name} {json.dumps(own, sort_keys=True)}"


def row_scenario(study: Study, s: dict[str, Any], *, plant: Config | None = None) -> Any:
    """The :class:`~suspension.scenario.Scenario` of a study's row: what the sweep runs for it, and
    what ``simulate`` runs with the same config, controller, preset or design file, inner loop and road.

    Parameters
    ----------
    study : Study
    s : dict
        One of ``study.scenarios``.
    plant : Config, optional
        :func:`design_plant` of ``study``, if already computed.

    Returns
    -------
    Scenario
        Its ``design_plant`` is :func:`design_plant`.

    Raises
    ------
    ParameterError
        A value the scenario refuses.

    Examples
    --------
    >>> st = parse_study({"study": {"duration_s": 0.5}, "parameters": {"controller": "lqr",
    ...                   "lqr.force_ref_n": [500.0, 2000.0], "road.height_m": 0.02}})
    >>> sc = row_scenario(st, st.scenarios[1])
    >>> sc.controller.name, sc.config.lqr.force_ref_n, sc.design_certified_for_plant
    ('lqr', 2000.0, None)
    """
    from suspension.scenario import make_scenario

    check_type("study", study, Study, "a parsed Study (load_study, parse_study)")
    cfg, road = split_config(s, study.base)
    return make_scenario(cfg, controller=controller_choice(s), inner=s["inner"], road=make_road(road),
                         duration_s=study.duration_s, dt_s=study.dt_s,
                         design_plant=design_plant(study) if plant is None else plant)


def _flatten(params: dict[str, Any]) -> dict[str, Any]:
    """``[parameters.lqr]`` / ``lqr.force_ref_n = ...`` written as TOML tables, as dotted names."""
    out: dict[str, Any] = {}
    for k, v in params.items():
        if isinstance(v, dict) and not _is_draw(v) and str(k).partition(".")[0] in (
                *_SECTIONS, *_GAINS, "road", "design"):
            for kk, vv in _flatten({f"{k}.{kk}": vv for kk, vv in v.items()}).items():
                if kk in out or kk in params:
                    raise ParameterError(f"study: {kk}: given twice (as a dotted name and in a table); give it once")
                out[kk] = vv
        else:
            if str(k) in out:
                raise ParameterError(f"study: {k}: given twice (as a dotted name and in a table); give it once")
            out[str(k)] = v
    return out


def _is_draw(v: dict) -> bool:
    return len(v) == 1 and next(iter(v)) in ("uniform", "normal", "choice")


def _zip_axis(key: str, v: Any, params: dict) -> tuple[str, ...]:
    """The names a zipped axis joins, every point checked: a list of lists, each as long as the names."""
    names = tuple(n.strip() for n in key.split(ZIP_SEPARATOR))
    if any(not n for n in names) or len(set(names)) != len(names):
        raise ParameterError(f"study: {key}: a zipped name joins two or more different names with"
                             f" {ZIP_SEPARATOR!r}, e.g. \"vehicle.spring_front_npm+vehicle.damper_front_nspm\"")
    for n in names:
        _check_name(n, params)
        if n in params:
            raise ParameterError(f"study: {n}: given alone and in the zipped {key}; give it once")
    example = "[[" + ", ".join(["a"] * len(names)) + "], [...]]"
    if not isinstance(v, list) or not v:
        raise ParameterError(f"study: {key} = {short_repr(v)}: a zipped axis is a non-empty list of lists of"
                             f" {len(names)} values each, {example}")
    for j, point in enumerate(v):
        if not isinstance(point, list) or len(point) != len(names):
            got = f"has {len(point)} values" if isinstance(point, list) else "is not a list"
            raise ParameterError(f"study: {key} = {short_repr(v)}: point {j} ({short_repr(point)}) {got};"
                                 f" each point must be a list of {len(names)} values, one for each of"
                                 f" {', '.join(names)} ({example})")
        for n, x in zip(names, point, strict=True):
            _scalar(n, x)
    return names


def _unzip(values: dict[str, Any], zipped: dict[str, tuple[str, ...]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in values.items():
        if k in zipped:
            out.update(zip(zipped[k], v, strict=True))
        else:
            out[k] = v
    return out


def _check_design_key(name: str) -> None:
    """``design.<field>`` / ``design.membership.<field>``: a name of the ``[design]`` table."""
    from suspension.design.overrides import membership_fields, settable_fields

    _, _, path = name.partition(".")
    head, _, sub = path.partition(".")
    fields, membership = settable_fields(), membership_fields()
    if head == "membership" and sub in membership:
        return
    if not sub and head in fields:
        return
    raise ParameterError(f"study: {name}: unknown parameter; design.<field> is one of {', '.join(sorted(fields))};"
                         f" design.membership.<field> one of {', '.join(sorted(membership))}")


def _check_designs(study: Study) -> None:
    """``preset``, ``design`` and ``design.*``: used by some row, a known preset, a design file that
    loads for the design plant with the rule count of its rows' controllers, not both in one row."""
    from suspension.design.overrides import check_overrides

    rows = study.scenarios
    names = sorted({s["controller"] for s in rows})
    for gains in _GAINS:  # lqr.* and backstepping.*: a study none of whose rows runs that controller refuses them
        keys = sorted({k for s in rows for k in s if k.startswith(gains + ".")})
        if keys and gains not in names:
            raise ParameterError(f"study: {keys[0]} = {short_repr(rows[0].get(keys[0]))}: no scenario's controller is"
                                 f" {gains} (controllers {', '.join(names)}); {gains}.* applies to {gains} rows")
    used = sorted({k for s in rows for k in s if k in _DESIGN_KEYS or k.startswith("design.")})
    if not used:
        return
    takes = [s for s in rows if s["controller"] in DESIGN_RULES]
    if not takes:
        k = used[0]
        raise ParameterError(f"study: {k} = {short_repr(rows[0].get(k))}: no scenario's controller takes an LMI"
                             f" design (controllers {', '.join(sorted({s['controller'] for s in rows}))}); {k}"
                             f" applies to {' and '.join(DESIGN_RULES)}")
    for s in rows:
        p = s.get("preset")
        if p is not None and p not in PRESETS:
            raise ParameterError(f"study: preset = {short_repr(p)}: unknown preset; allowed: {', '.join(PRESETS)}")
        d = s.get("design")
        if d is not None and (not isinstance(d, str) or not d.strip()):
            raise ParameterError(f"study: design = {short_repr(d)}: must be a design file's path (text)")
    plant = design_plant(study)
    loaded: dict[str, Any] = {}
    checked: set[Any] = set()
    for s in takes:
        p, d = s.get("preset"), s.get("design")
        if p is not None and d is not None:
            raise ParameterError(f"study: preset = {p!r} with design = {d!r} in one scenario: a design file carries"
                                 " its own preset; give one or the other")
        if d is not None:
            if d not in loaded:
                from suspension.design import load_design

                try:
                    loaded[d] = load_design(d, plant.vehicle)
                except ParameterError as exc:
                    raise ParameterError(f"study: design = {d!r}: {exc}") from None
            want = DESIGN_RULES[s["controller"]]
            if loaded[d].n_rules != want:
                raise ParameterError(f"study: design = {d!r}: holds a {loaded[d].n_rules}-rule design; controller"
                                     f" {s['controller']} needs {want} rule{'s' if want > 1 else ''}")
        cfg = split_config(s, study.base)[0]
        key = (cfg.design, p)
        if cfg.design and d is None and key not in checked:
            try:
                check_overrides(dataclasses.replace(plant, design=cfg.design), p)
            except ParameterError as exc:
                raise ParameterError(f"study: {exc}") from None
            checked.add(key)


def _validate(i: int, s: dict[str, Any], study: Study, plant: Config) -> None:
    """Scenario ``i`` as the engine will see it, built as a sweep runs it (:func:`row_scenario`):
    names, parameters, its road over the whole run and RK4's step limit for its car and inner loop,
    so no chunk fails on an input (checked here, before anything is written)."""
    if s["controller"] not in CONTROLLERS:
        raise ParameterError(f"study: scenario {i}: controller = {s['controller']!r}: allowed {', '.join(CONTROLLERS)}")
    if s["inner"] not in INNERS:
        raise ParameterError(f"study: scenario {i}: inner = {s['inner']!r}: allowed {', '.join(INNERS)}")
    try:
        row_scenario(study, s, plant=plant)
    except ParameterError as exc:
        raise ParameterError(f"study: scenario {i}: {exc}") from None
    except TypeError as exc:
        raise ParameterError(f"study: scenario {i}: {exc}") from None


def scenario_config(s: dict[str, Any]) -> tuple[Config, Any]:
    """The Config and the Road of a flat scenario dict (:func:`split_config`, :func:`make_road`).

    Parameters
    ----------
    s : dict
        A scenario of :attr:`Study.scenarios`.

    Returns
    -------
    (Config, Road)

    Raises
    ------
    ParameterError
        A parameter or road field that is refused.

    Examples
    --------
    >>> cfg, road = scenario_config({"vehicle.sprung_mass_kg": 1400.0, "road.kind": "bump", "road.height_m": 0.05})
    >>> type(road).__name__, road.height_m
    ('BumpRoad', 0.05)
    """
    cfg, road = split_config(s)
    return cfg, make_road(road)


def make_road(spec: dict[str, Any]) -> Any:
    """The Road of a study's road fields (``kind`` and that kind's fields, see :data:`ROAD_KINDS`).

    Parameters
    ----------
    spec : dict
        ``kind`` (default ``"bump"``) and the fields of that road kind, without the ``road.`` prefix.

    Returns
    -------
    Road
        A :mod:`suspension.model.road` road.

    Raises
    ------
    ParameterError
        An unknown kind, a field that kind does not have, a missing height or amplitude, a
        value the road refuses.

    Examples
    --------
    >>> make_road({"kind": "sine", "amplitude_m": 0.01, "wavelength_m": 4.0}).amplitude_m
    0.01
    >>> make_road({"kind": "bump", "amplitude_m": 0.01})
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: road.amplitude_m: not a parameter of a bump road (...)
    """
    from suspension.model.road import BumpRoad, ISO8608Road, SineRoad, StepRoad, preset

    if not isinstance(spec, dict):
        raise ParameterTypeError(f"road = {short_repr(spec)}: must be a dict of road fields (kind and that kind's)")
    spec = dict(spec)
    allow = spec.pop("allow_implausible", False)
    kind = spec.get("kind", "bump")
    if kind not in ROAD_KINDS:
        raise ParameterError(f"road.kind = {kind!r}: allowed {', '.join(ROAD_KINDS)}")
    kw = {k: v for k, v in spec.items() if k != "kind"}
    extra = sorted(set(kw) - set(ROAD_KINDS[kind]))
    if extra:
        raise ParameterError(f"road.{extra[0]}: not a parameter of a {kind} road ({', '.join(ROAD_KINDS[kind])})")
    if kind in ("mild", "malevolent"):
        return preset(kind, kw.get("speed_mps"), allow_implausible=allow)
    if kind == "iso8608":
        seed = kw.get("seed")
        if isinstance(seed, float) and seed.is_integer():  # TOML or a draw may give 3.0 for 3
            kw["seed"] = int(seed)
        return ISO8608Road(**kw, allow_implausible=allow)
    if kind == "bump" and "height_m" not in kw:
        raise ParameterError("road.height_m: a bump road needs a height")
    cls = {"bump": BumpRoad, "sine": SineRoad, "step": StepRoad}[kind]
    if kind == "sine" and "amplitude_m" not in kw:
        raise ParameterError("road.amplitude_m: a sine road needs an amplitude")
    if kind == "step" and "height_m" not in kw:
        raise ParameterError("road.height_m: a step road needs a height")
    return cls(**kw, allow_implausible=allow)
