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
``seed`` for ISO 8608) and ``vehicle.``/``actuator.``/``arc.<field>`` of :mod:`suspension.model.params`.
Every value must lie in its plausible range (``PLAUSIBLE`` of :mod:`suspension.model.params`); a
study of values beyond it says so deliberately with a ``[research]`` table,
``allow_implausible = true``, and every row of its results then carries
``in.research.allow_implausible``. ``duration_s`` is a whole number of steps ``dt_s``.
Controllers are designed once for the base vehicle (the study's fixed vehicle values): a swept
vehicle parameter changes the plant, not the controller, as a real car's would.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from suspension.exceptions import ParameterError, ParameterTypeError
from suspension.model.params import ActuatorParams, ArcParams, Config, ResearchParams, VehicleParams, read_toml
from suspension.registry import CONTROLLERS  # the names are defined once, in the registry
from suspension.registry import INNER as INNERS
from suspension.validation import check_callable, check_number, check_whole_steps, short_repr

__all__ = ["Study", "load_study", "parse_study", "make_road", "split_config", "scenario_config", "MAX_SCENARIOS",
           "MAX_STEPS"]

ROAD_KINDS = {"bump": ("height_m", "length_m", "speed_mps", "start_m", "side"),
              "sine": ("amplitude_m", "wavelength_m", "speed_mps", "side"),
              "step": ("height_m", "start_m", "length_m", "ramp_m", "speed_mps", "side"),
              "iso8608": ("road_class", "speed_mps", "seed", "length_m", "dx_m", "n_min", "n_max", "ramp_m"),
              "mild": ("speed_mps",), "malevolent": ("speed_mps",)}
_SECTIONS = {"vehicle": VehicleParams, "actuator": ActuatorParams, "arc": ArcParams}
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
        The names that vary between scenarios.
    source : dict
        The study as written (its hash marks an output folder as this study's).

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


def load_study(path: str | Path, progress: Callable[[int, int], None] | None = None) -> Study:
    """Read, expand and validate a study file (TOML; see the module docstring).

    Parameters
    ----------
    path : str or Path
        The study file.
    progress : callable, optional
        ``progress(done, total)`` while the scenarios are checked (see :func:`parse_study`).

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
    return parse_study(read_toml(path, "study"), progress=progress)


def _num(entry: str, v: Any, kind: type = float, lo: float | None = None, strict: bool = True,
         hi: float | None = None) -> Any:
    x = check_number(f"study: {entry}", v, lo=lo, strict=strict, hi=hi, integer=kind is int, whole=True)
    if kind is int:  # an int as written (a float would round a large seed), 3.0 as 3
        return int(v) if isinstance(v, int) else int(x)
    return x


#: The largest seed a study takes: numpy's generators take any, but a seed is written, read back and
#: compared, and 2^63 - 1 is the largest every JSON and parquet reader keeps exactly.
MAX_SEED = 2 ** 63 - 1


def parse_study(data: dict[str, Any], progress: Callable[[int, int], None] | None = None) -> Study:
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
    axes: dict[str, list] = {}
    draws: dict[str, tuple[str, list]] = {}
    fixed: dict[str, Any] = {}
    for name_, v in params.items():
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
            scenarios.append({**fixed, **dict(zip(names, combo, strict=True))})
        swept = tuple(names)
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
            scenarios.append({**fixed, **{n: cols[n][k] for n in cols}})
        swept = tuple(sorted(cols))
    if research.allow_implausible:  # every scenario carries the switch (and its results row says so)
        scenarios = [{**s, RESEARCH_KEY: True} for s in scenarios]
    scenarios = [_defaults(s) for s in scenarios]
    seen: set[str] = set()  # scenarios that differ only in the controller are checked once
    n = len(scenarios)
    for i, s in enumerate(scenarios):
        key = repr(sorted((k, repr(v)) for k, v in s.items() if k != "controller"))
        if s["controller"] not in CONTROLLERS or key not in seen:
            _validate(i, s, duration, dt)
            if len(seen) < _SEEN_MAX:
                seen.add(key)
        if progress is not None and ((i + 1) % PROGRESS_EVERY == 0 or i + 1 == n):
            progress(i + 1, n)
    return Study(name, kind, duration, dt, chunk, tuple(scenarios), swept, data)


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
    if name in ("controller", "inner"):
        return
    section, _, field = name.partition(".")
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
    raise ParameterError(f"study: {name}: unknown parameter; names are controller, inner, road.<field>,"
                         " vehicle.<field>, actuator.<field>, arc.<field>")


def _defaults(s: dict[str, Any]) -> dict[str, Any]:
    return {"controller": "passive", "inner": "ideal", "road.kind": "bump", **s}


def split_config(s: dict[str, Any]) -> tuple[Config, dict[str, Any]]:
    """The Config and the road fields of a flat scenario dict.

    Parameters
    ----------
    s : dict
        A scenario of :attr:`Study.scenarios` (``vehicle.``/``actuator.``/``arc.``/``road.<field>``;
        other keys such as ``controller`` are left out).

    Returns
    -------
    (Config, dict)
        The configuration (defaults for what ``s`` does not set) and the road's fields without
        the ``road.`` prefix.

    Raises
    ------
    ParameterError
        A parameter value the configuration refuses.

    Examples
    --------
    >>> cfg, road = split_config({"controller": "lqr", "vehicle.sprung_mass_kg": 1400.0, "road.height_m": 0.05})
    >>> cfg.vehicle.sprung_mass_kg, road
    (1400.0, {'height_m': 0.05})
    """
    if not isinstance(s, dict):
        raise ParameterTypeError(f"scenario = {short_repr(s)}: must be a dict of parameters (a Study's scenario)")
    parts: dict[str, dict[str, Any]] = {"vehicle": {}, "actuator": {}, "arc": {}}
    road: dict[str, Any] = {}
    allow = s.get(RESEARCH_KEY, False) is True
    for k, v in s.items():
        sec, _, f = str(k).partition(".")
        if sec in parts:
            parts[sec][f] = v
        elif sec == "road":
            road[f] = v
    cfg = Config(*(_SECTIONS[sec].from_dict(parts[sec], allow_implausible=allow) for sec in parts),
                 research=ResearchParams(allow))
    if allow:  # the road's numbers too
        road["allow_implausible"] = True
    return cfg, road


def _validate(i: int, s: dict[str, Any], duration_s: float, dt_s: float) -> None:
    """Scenario ``i`` as the engine will see it: names, parameters, its road over the whole run
    and RK4's step limit for its car and inner loop, so no chunk fails on an input (checked here,
    before anything is written)."""
    from suspension.registry import make_inner
    from suspension.simulation.engine import validate_batch

    if s["controller"] not in CONTROLLERS:
        raise ParameterError(f"study: scenario {i}: controller = {s['controller']!r}: allowed {', '.join(CONTROLLERS)}")
    if s["inner"] not in INNERS:
        raise ParameterError(f"study: scenario {i}: inner = {s['inner']!r}: allowed {', '.join(INNERS)}")
    try:
        cfg, road = split_config(s)
        validate_batch(cfg.vehicle, make_road(road), make_inner(s["inner"], cfg), duration_s=duration_s, dt_s=dt_s)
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
