"""Controllers side by side: any set of outer controllers on one road through one inner loop.

:func:`compare` runs each controller once with :func:`suspension.simulation.engine.simulate`
(the same call ``suspension simulate`` makes, so a row equals that command's ``metrics.json``),
tabulates :func:`suspension.simulation.metrics.metrics` one row per controller and, for a random
(ISO 8608) road, estimates each body-acceleration PSD (Welch, :func:`body_accel_psd`): overlaid
time traces of a random road are unreadable, its spectrum is not. :func:`write_comparison`
writes ``metrics.csv``, ``metrics.md``, ``panels.png``, ``compare.json`` and, for a random road,
``psd.png`` and ``psd.csv``, all or none.

Controllers are built by name through :mod:`suspension.registry` (:func:`build_controllers`):
``fuzzy-hinf`` and ``hinf`` get their design from a design file (the one whose rule count they
blend) or from a :class:`~suspension.design.DesignCache`, exactly as ``simulate`` gets it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from suspension.exceptions import ParameterError, ParameterTypeError
from suspension.model.params import CORNERS, Config
from suspension.model.road import ISO8608Road, Road
from suspension.outputs import atomic_dir, to_json, write_table
from suspension.registry import CONTROLLERS, INNER, make_inner
from suspension.simulation.engine import simulate, validate_batch
from suspension.simulation.metrics import check_sample_rate, metrics, wk_filter
from suspension.simulation.results import Results
from suspension.validation import check_array, check_callable, check_number, check_path, check_type, short_repr

if TYPE_CHECKING:  # annotations only
    from suspension.design import DesignCache, HinfSpec

__all__ = ["Comparison", "compare", "parse_controllers", "build_controllers", "body_accel_psd", "wk_gain",
           "metric_unit", "metrics_markdown", "write_comparison", "PSD_SEGMENT_S", "PSD_CORNER", "OUTPUTS"]

#: Length (s) of a Welch segment of :func:`body_accel_psd` (0.25 Hz resolution); a shorter run is one segment.
PSD_SEGMENT_S = 4.0
#: The corner whose body acceleration the PSD shows (the corner of the panels and the paper's figures).
PSD_CORNER = "FR"
#: The files :func:`write_comparison` writes: always, and for a random road in addition.
OUTPUTS = {"always": ("metrics.csv", "metrics.md", "panels.png", "compare.json"),
           "random road": ("psd.png", "psd.csv")}

_OPTIONS = {"controllers": "controllers", "design_path": "design_path", "preset": "preset"}


def _opt(option_names: Mapping[str, str] | None, key: str) -> str:
    return (option_names or {}).get(key, _OPTIONS[key])


def parse_controllers(spec: str | Sequence[str], option: str = "controllers") -> tuple[str, ...]:
    """The controller names of a comma-separated list (or a sequence), checked: known, each once, at least one.

    Parameters
    ----------
    spec : str or sequence of str
        ``"passive,lqr,fuzzy-hinf"`` (spaces around the names are ignored), or the names.
    option : str
        The option or field the list came from, for the message (the CLI passes ``--controllers``).

    Returns
    -------
    tuple of str
        The names in the order given.

    Raises
    ------
    ParameterError
        An empty list or item, a name not in :data:`suspension.registry.CONTROLLERS`, or a name
        given twice; the message names ``option``, the value and what is allowed.

    Examples
    --------
    >>> parse_controllers("passive, lqr")
    ('passive', 'lqr')
    >>> parse_controllers("passive,skyhook")
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: controllers = 'passive,skyhook': unknown controller 'skyhook'; allowed: ...
    """
    allowed = f"allowed: {', '.join(CONTROLLERS)}"
    if isinstance(spec, str):
        shown = spec
        items = [s.strip() for s in spec.split(",")]
    elif isinstance(spec, Sequence) and all(isinstance(s, str) for s in spec):
        shown = ",".join(spec)
        items = [s.strip() for s in spec]
    else:
        raise ParameterError(f"{option} = {spec!r}: must be a comma-separated list of controller names; {allowed}")
    if not any(items):
        raise ParameterError(f"{option} = {shown!r}: names no controller; give one or more, comma-separated;"
                             f" {allowed}")
    seen: list[str] = []
    for name in items:
        if not name:
            raise ParameterError(f"{option} = {shown!r}: has an empty item; give names separated by single"
                                 f" commas; {allowed}")
        if name not in CONTROLLERS:
            raise ParameterError(f"{option} = {shown!r}: unknown controller {name!r}; {allowed}")
        if name in seen:
            raise ParameterError(f"{option} = {shown!r}: {name} is given twice; give each controller once")
        seen.append(name)
    return tuple(seen)


def build_controllers(cfg: Config, names: Sequence[str], *, design_path: str | Path | None = None,
                      preset: str | None = None, cache: DesignCache | None = None,
                      on_solve: Callable[[HinfSpec], None] | None = None,
                      option_names: Mapping[str, str] | None = None) -> dict[str, Any]:
    """Each named controller, built once through the registry, its design (if any) checked.

    A design file goes to the listed controller whose rule count it holds (16: ``fuzzy-hinf``,
    1: ``hinf``); any other design controller gets ``preset``'s design (default ``paper``) from
    ``cache``, as :func:`suspension.registry.design_for` gives it. ``design_path`` and ``preset``
    together, or with no design controller listed, are refused, not ignored.

    Parameters
    ----------
    cfg : Config
    names : sequence of str, or a comma-separated list
        Controllers, each ``[LABEL=]NAME[@PRESET|@DESIGN.json]``
        (:func:`suspension.scenario.parse_controller_choices`): a controller may be listed more than
        once with different designs, each under its own label.
    design_path : str or Path, optional
        A design file (``suspension design --out``), checked against ``cfg.vehicle`` and re-certified.
    preset : {"clearance", "paper", "physical"}, optional
        The LMI preset of the design controllers without a file (default ``clearance``).
    cache : DesignCache, optional
        Holds or solves the preset designs; needed when a design controller has no file.
    on_solve : callable, optional
        Called with the spec before a design is solved.
    option_names : mapping of str to str, optional
        How the messages name ``controllers``, ``design_path`` and ``preset`` (the CLI: its flags).

    Returns
    -------
    dict of str to controller
        Label -> outer controller, in the order of ``names``.

    Raises
    ------
    ParameterError
        A bad list, ``design_path`` with ``preset``, either with no design controller listed, a
        file whose rule count no listed controller blends, and every refusal of
        :func:`~suspension.registry.design_for` and :func:`~suspension.design.load_design`.

    Examples
    --------
    >>> from suspension.model.params import Config
    >>> {k: type(v).__name__ for k, v in build_controllers(Config(), ["passive", "lqr"]).items()}
    {'passive': 'PassiveController', 'lqr': 'PDCController'}
    >>> build_controllers(Config(), ["passive"], preset="paper")
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: preset = 'paper': controllers passive take no LMI design; ...
    """
    from suspension.scenario import build_controllers as build  # the one place controllers are built

    check_type("cfg", cfg, Config, "a suspension.model.params.Config")
    return build(cfg, names, design_path=design_path, preset=preset, cache=cache, on_solve=on_solve,
                 option_names=option_names)


def body_accel_psd(accel: np.ndarray, dt_s: float, segment_s: float = PSD_SEGMENT_S) -> tuple[np.ndarray, np.ndarray]:
    """One-sided power spectral density of an acceleration record by Welch's method.

    Hann window, segments of ``segment_s`` (the whole record when it is shorter) overlapping by
    half, each segment's mean removed, density scaling: ``sum(psd) * df`` is the signal's
    variance, so ``sqrt`` of it is the RMS about the mean.

    Parameters
    ----------
    accel : ndarray
        (T,) acceleration samples (m/s^2) at a constant step.
    dt_s : float
        The step (s).
    segment_s : float
        Length of a Welch segment (s); the frequency resolution is about ``1 / segment_s`` Hz.

    Returns
    -------
    frequency_hz : ndarray
        0 ... ``1 / (2 dt_s)`` Hz.
    psd : ndarray
        ((m/s^2)^2/Hz) at ``frequency_hz``.

    Raises
    ------
    ParameterError
        ``dt_s`` or ``segment_s`` not a finite number > 0, fewer than 8 samples, or a sample that
        is not a finite number.

    Examples
    --------
    A 2 m/s^2 sine at 5 Hz has a variance of 2^2 / 2 = 2, all of it near 5 Hz:

    >>> import numpy as np
    >>> t = np.arange(0.0, 8.0, 1e-3)
    >>> f, p = body_accel_psd(2.0 * np.sin(2 * np.pi * 5.0 * t), 1e-3)
    >>> round(float(np.sum(p) * (f[1] - f[0])), 3), float(f[np.argmax(p)])
    (2.0, 5.0)
    """
    from scipy import signal as sps

    dt_s = check_number("dt_s", dt_s, lo=0.0, unit="s", whole=True)
    segment_s = check_number("segment_s", segment_s, lo=0.0, unit="s", whole=True)
    x = check_array("accel", accel, finite=False)
    if x.ndim != 1 or x.size < 8:
        raise ParameterError(f"accel of shape {x.shape}: must be one record of at least 8 samples")
    if not np.all(np.isfinite(x)):
        raise ParameterError("accel: holds a sample that is not a finite number; a diverged run has no spectrum")
    nperseg = int(min(x.size, max(8, round(segment_s / dt_s))))
    return sps.welch(x, fs=1.0 / dt_s, window="hann", nperseg=nperseg, noverlap=nperseg // 2,
                     detrend="constant", scaling="density")


def wk_gain(frequency_hz: np.ndarray) -> np.ndarray:
    """The gain |Wk(j 2 pi f)| of the ISO 2631-1 weighting (:func:`suspension.simulation.metrics.wk_filter`).

    Parameters
    ----------
    frequency_hz : ndarray
        Frequencies (Hz).

    Returns
    -------
    ndarray
        The gain (-), shaped like ``frequency_hz``.

    Examples
    --------
    >>> import numpy as np
    >>> np.round(wk_gain(np.array([1.0, 4.0, 8.0])), 3).tolist()  # ISO 2631-1 Table 3
    [0.482, 0.967, 1.036]
    """
    num, den = wk_filter()
    s = 2j * np.pi * check_array("frequency_hz", frequency_hz)
    return np.abs(np.polyval(num, s) / np.polyval(den, s))


def metric_unit(name: str, signal_units: Mapping[str, str]) -> str:
    """The SI unit of a metric of :func:`suspension.simulation.metrics.metrics`, from its name
    (:func:`suspension.simulation.names.unit`, the one table of metric names).

    Parameters
    ----------
    name : str
        A metric name (``rms_body_accel_FR``, ``vdv_heave_accel``, ``bumpstop_contacts_total``, ...).
    signal_units : mapping of str to str
        The unit of each recorded signal (``Results.units``), for ``rms_``/``peak_`` metrics.

    Returns
    -------
    str
        The unit; ``-`` for a ratio, ``count`` for a count, ``""`` when the name is not known.

    Raises
    ------
    ParameterTypeError
        ``name`` not a str or ``signal_units`` not a mapping.

    Examples
    --------
    >>> metric_unit("rms_deflection_FR", {"deflection": "m"}), metric_unit("vdv_body_accel_RL", {})
    ('m', 'm/s^1.75')
    """
    check_type("name", name, str)
    if not isinstance(signal_units, Mapping):
        raise ParameterTypeError(f"signal_units = {short_repr(signal_units)}: must be a mapping of signal name to unit")
    from suspension.simulation.names import unit  # the one table of metric names and units

    try:
        return unit(name, signal_units)
    except ParameterError:
        return ""


@dataclass(frozen=True)
class Comparison:
    """What :func:`compare` computed.

    Attributes
    ----------
    controllers : tuple of str
        The controllers' labels, in the order run.
    road : Road
        The one road every controller ran on.
    inner : str
        The one inner loop's name.
    duration_s, dt_s : float
        Simulated time and RK4 step (s).
    runs : dict of str to Results
        Label -> the recorded run (one scenario).
    table : list of dict
        One row per controller: ``controller``, then every metric of
        :func:`suspension.simulation.metrics.metrics` under the names ``metrics.json`` uses.
    units : dict of str to str
        The unit of every metric column (:func:`metric_unit`).
    psd : dict or None
        For a random road: ``frequency_hz`` (ndarray, Hz), ``psd`` (label -> ndarray, the PSD
        ((m/s^2)^2/Hz) of :data:`PSD_CORNER`'s body acceleration, :func:`body_accel_psd`) and
        ``segment_s`` (the Welch segment, s); ``None`` for any other road.
    controller_objects : dict
        Label -> the controller object that ran.
    """

    controllers: tuple[str, ...]
    road: Road
    inner: str
    duration_s: float
    dt_s: float
    runs: dict[str, Results]
    table: list[dict[str, Any]]
    units: dict[str, str]
    psd: dict[str, Any] | None
    controller_objects: dict[str, Any]


def compare(cfg: Config, controllers: Sequence[str] | Mapping[str, Any], road: Road, inner: str = "ideal", *,
            duration_s: float = 3.0, dt_s: float = 1e-3, design_path: str | Path | None = None,
            preset: str | None = None, cache: DesignCache | None = None,
            on_solve: Callable[[HinfSpec], None] | None = None,
            on_block: Callable[[str, int, int], None] | None = None,
            psd_segment_s: float = PSD_SEGMENT_S,
            option_names: Mapping[str, str] | None = None) -> Comparison:
    """Run every controller on ``road`` with one inner loop; tabulate their metrics.

    Each controller runs alone (``engine.simulate(cfg.vehicle, road, controller, make_inner(inner,
    cfg), duration_s=..., dt_s=..., labels=[name])``, what ``suspension simulate`` runs), so its
    row equals that run's ``metrics.json`` to the bit. Everything is checked before the first
    design is loaded or solved and before the first run: the list, ``inner``, ``dt_s`` (the
    ISO 2631-1 weighting needs >= 250 Hz, and RK4's stability limit), ``duration_s`` and the
    road against the run (:func:`suspension.simulation.engine.validate_batch`).

    Parameters
    ----------
    cfg : Config
    controllers : sequence of str, or mapping of str to controller
        Controllers ``[LABEL=]NAME[@PRESET|@DESIGN.json]`` (names from
        :data:`suspension.registry.CONTROLLERS`, built by :func:`build_controllers`; a name may be listed
        twice with different designs and labels: ``["passive", "paper=fuzzy-hinf@paper", "fuzzy-hinf"]``),
        or label -> an outer controller object of your own (``design_path``/``preset`` then refused).
    road : Road
        Every controller's road (:func:`suspension.model.road.parse_road` makes one from a spec).
    inner : str
        One of :data:`suspension.registry.INNER`, for every controller.
    duration_s, dt_s : float
        Simulated time and RK4 step (s).
    design_path, preset, cache, on_solve
        Where the design controllers' designs come from (see :func:`build_controllers`).
    on_block : callable, optional
        Progress: called with (label, samples done, samples in all) during each run.
    psd_segment_s : float
        Welch segment (s) of the PSD of a random road (:func:`body_accel_psd`).
    option_names : mapping of str to str, optional
        How messages name ``controllers``, ``design_path``, ``preset`` (the CLI passes its flags).

    Returns
    -------
    Comparison

    Raises
    ------
    ParameterError
        A bad input (see above and :func:`build_controllers`), before any run.
    DivergedError
        A controller's run did not reach the end (the message names it): it has no metrics.

    Examples
    --------
    >>> from suspension.model.params import Config
    >>> from suspension.model.road import preset
    >>> c = compare(Config(), ["passive", "lqr"], preset("mild"), duration_s=0.2)
    >>> [r["controller"] for r in c.table], c.psd is None
    (['passive', 'lqr'], True)
    >>> c.table[0]["rms_force_FR"], c.table[1]["rms_force_FR"] > 0  # passive pushes nothing
    (0.0, True)
    """
    o_ctrl = _opt(option_names, "controllers")
    check_type("cfg", cfg, Config, "a suspension.model.params.Config")
    if on_block is not None:
        check_callable("on_block", on_block, "a callable (label, samples done, samples in all)")
    if on_solve is not None:
        check_callable("on_solve", on_solve, "a callable (spec) -> None")
    if design_path is not None:
        check_path(_opt(option_names, "design_path"), design_path)
    own = isinstance(controllers, Mapping)
    if own:
        if not controllers:
            raise ParameterError(f"{o_ctrl} = {{}}: names no controller; give one or more")
        for label, obj in controllers.items():
            if not isinstance(label, str) or not label.strip() or not callable(obj):
                raise ParameterError(f"{o_ctrl}[{label!r}] = {short_repr(obj)}: must map a non-empty label to an outer"
                                     " controller (a callable (obs, car) -> forces)")
        for option, value in (("design_path", design_path), ("preset", preset)):
            if value is not None:
                raise ParameterError(f"{_opt(option_names, option)} = {str(value)!r}: applies to controllers given"
                                     " by name only; a controller object carries its own design")
        names = tuple(controllers)
    else:
        from suspension.scenario import parse_controller_choices

        names = tuple(c.label for c in parse_controller_choices(controllers, o_ctrl))
    if inner not in INNER:
        raise ParameterError(f"inner = {inner!r}: unknown; allowed: {', '.join(INNER)}")
    check_sample_rate(dt_s, "dt_s")
    duration_s = check_number("duration_s", duration_s, lo=0.0, unit="s", whole=True)
    check_number("psd_segment_s", psd_segment_s, lo=0.0, unit="s", whole=True)
    if not isinstance(road, Road):
        raise ParameterError(f"road = {road!r}: must be a Road (suspension.model.road.parse_road makes one)")
    # the road against the run, and RK4's step limit for car and inner loop, as each run will check them
    validate_batch(cfg.vehicle, road, make_inner(inner, cfg), duration_s=duration_s, dt_s=dt_s)
    if own:
        objects = dict(controllers)
    else:
        objects = build_controllers(cfg, controllers, design_path=design_path, preset=preset, cache=cache,
                                    on_solve=on_solve, option_names=option_names)
    runs: dict[str, Results] = {}
    table: list[dict[str, Any]] = []
    for name in names:
        cb = None if on_block is None else (lambda done, total, _n=name: on_block(_n, done, total))
        res = simulate(cfg.vehicle, road, objects[name], make_inner(inner, cfg), duration_s=duration_s,
                       dt_s=dt_s, labels=[name], on_block=cb)
        table.append({"controller": name, **metrics(res)})  # raises DivergedError naming the label
        runs[name] = res
    signal_units = dict(next(iter(runs.values())).units)
    units = {k: metric_unit(k, signal_units) for row in table for k in row if k != "controller"}
    psd = None
    if isinstance(road, ISO8608Road):
        c = CORNERS.index(PSD_CORNER)
        psd = {"frequency_hz": None, "psd": {}, "segment_s": min(float(psd_segment_s), float(duration_s))}
        for name, res in runs.items():
            psd["frequency_hz"], psd["psd"][name] = body_accel_psd(res["body_accel"][:, 0, c], dt_s, psd_segment_s)
    return Comparison(names, road, inner, float(duration_s), float(dt_s), runs, table, units, psd, objects)


def _fmt(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v))
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return f"{float(v):.4g}"
    return str(v)


def metrics_markdown(comparison: Comparison, road_label: str | None = None) -> str:
    """The metrics table as markdown: one row per metric, one column per controller, with units.

    Parameters
    ----------
    comparison : Comparison
    road_label : str, optional
        How the heading names the road (default: its kind and settings).

    Returns
    -------
    str
        A heading line and a markdown table (4 significant digits; ``metrics.csv`` has every digit).

    Examples
    --------
    >>> from suspension.model.params import Config
    >>> from suspension.model.road import preset
    >>> md = metrics_markdown(compare(Config(), ["passive"], preset("mild"), duration_s=0.2))
    >>> md.splitlines()[2].startswith("| metric | unit | passive |")
    True
    """
    c = check_type("comparison", comparison, Comparison, "a Comparison (what compare returns)")
    keys = list(dict.fromkeys(k for row in c.table for k in row if k != "controller"))
    lines = [f"Controllers on road {road_label or _road_text(c.road)}, inner loop {c.inner}, {c.duration_s:g} s at dt ="
             f" {c.dt_s:g} s.", "",
             "| metric | unit | " + " | ".join(c.controllers) + " |", "|---|---|" + "---|" * len(c.controllers)]
    for k in keys:
        lines.append(f"| {k} | {c.units.get(k, '')} | " + " | ".join(_fmt(row.get(k)) for row in c.table) + " |")
    return "\n".join(lines) + "\n"


_ROAD_INTERNALS = ("kind", "generator", "block_points", "filter_points", "gd_n0_m3", "n0_cycle_per_m", "sha256")


def _road_text(road: Road) -> str:
    d = road.describe()
    kind = d.get("kind") or type(road).__name__
    rest = ", ".join(f"{k} = {v}" for k, v in d.items() if k not in _ROAD_INTERNALS
                     and isinstance(v, (int, float, str)) and len(str(v)) <= 40)
    return f"{kind} ({rest})" if rest else str(kind)


def write_comparison(comparison: Comparison, out: str | Path, *, provenance: Mapping[str, Any] | None = None,
                     rattle_limit_m: float | None = None, road_label: str | None = None,
                     config_file: str | None = None) -> list[str]:
    """Write a comparison to ``out`` atomically: all files (:data:`OUTPUTS`) or none.

    ``metrics.csv`` (``controller``, then every metric), ``metrics.md`` (:func:`metrics_markdown`),
    ``panels.png`` (the six panels of :data:`suspension.analysis.plots.PANELS`, one line per
    controller in its :func:`~suspension.analysis.plots.controller_colours` colour), ``compare.json``
    (``provenance``'s entries, the metrics per controller and their units, and the PSD settings)
    and, for a random road, ``psd.png`` (each controller's body-acceleration PSD with the Wk
    weighting's gain) and ``psd.csv`` (``frequency_hz``, then ``psd_body_accel_<C>_<controller>`` in
    (m/s^2)^2/Hz).

    Parameters
    ----------
    comparison : Comparison
    out : str or Path
        The output folder (created; an existing one is added to).
    provenance : mapping, optional
        :func:`suspension.outputs.provenance`'s block, recorded in ``compare.json``.
    rattle_limit_m : float, optional
        Drawn on the deflection panel.
    road_label : str, optional
        How titles and headings name the road (the CLI: its ``--road``; default: its kind and settings).
    config_file : str, optional
        The configuration file the car came from, named in the figures' titles (default: none, the defaults).

    Returns
    -------
    list of str
        The names of the files written.

    Raises
    ------
    SimulationError
        A metric that is not a number (nothing is written).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from suspension.model.params import Config
    >>> from suspension.model.road import preset
    >>> c = compare(Config(), ["passive", "lqr"], preset("mild"), duration_s=0.2)
    >>> write_comparison(c, pathlib.Path(tempfile.mkdtemp()) / "cmp")
    ['metrics.csv', 'metrics.md', 'panels.png', 'compare.json']
    """
    from suspension.analysis.plots import (
        config_note,
        controller_colours,
        plot_panels,
        plot_psd,
        road_title,
        system_label,
    )

    c = check_type("comparison", comparison, Comparison, "a Comparison (what compare returns)")
    check_path("out", out)
    if provenance is not None and not isinstance(provenance, Mapping):
        raise ParameterTypeError(f"provenance = {short_repr(provenance)}: must be a mapping (outputs.provenance)")
    if rattle_limit_m is not None:
        check_number("rattle_limit_m", rattle_limit_m, lo=0.0, unit="m", whole=True)
    if road_label is not None:
        check_type("road_label", road_label, str)
    if config_file is not None:
        check_type("config_file", config_file, str)
    road_text = road_label or _road_text(c.road)
    note = config_note(config_file)
    data = {**(provenance or {}), "controllers": list(c.controllers),
            "engines": {n: r.meta.get("engine") for n, r in c.runs.items()},
            "command_paths": {n: r.meta.get("command_path") for n, r in c.runs.items()},
            "metrics": {row["controller"]: {k: v for k, v in row.items() if k != "controller"} for row in c.table},
            "units": c.units}
    if c.psd is not None:
        data["psd"] = {"signal": f"body_accel_{PSD_CORNER}", "method": "welch, hann, 50 % overlap, mean removed",
                       "segment_s": c.psd["segment_s"], "unit": "(m/s^2)^2/Hz"}
    text = to_json(data, what="compare.json")  # a NaN is an error before the folder is made
    written = list(OUTPUTS["always"])
    with atomic_dir(out) as tmp:
        write_table(tmp / "metrics.csv", c.table, columns=["controller", *c.units])
        (tmp / "metrics.md").write_text(metrics_markdown(c, road_text), encoding="utf-8")
        colour = controller_colours(c.controllers)  # your own controllers' too, the same in both figures
        # each line named by the design it flies and the inner loop; the title says the road and speed
        legend = {n: system_label(n, c.controller_objects.get(n), c.inner) for n in c.controllers}
        plot_panels({legend[n]: c.runs[n] for n in c.controllers}, tmp / "panels.png",
                    title=f"{len(c.controllers)} controllers on {road_title(c.road, road_text)}, inner loop {c.inner}"
                    f"{note}",
                    rattle_limit_m=rattle_limit_m, colours={legend[n]: colour[n] for n in c.controllers})
        (tmp / "compare.json").write_text(text, encoding="utf-8")
        if c.psd is not None:
            f = c.psd["frequency_hz"]
            label = {n: f"{legend[n]}: Wk RMS {data['metrics'][n]['wk_rms_body_accel_' + PSD_CORNER]:.3g} m/s²"
                     for n in c.controllers}
            plot_psd(f, {label[n]: c.psd["psd"][n] for n in c.controllers}, tmp / "psd.png",
                     weighting=wk_gain(f), colours={label[n]: colour[n] for n in c.controllers},
                     title=f"{PSD_CORNER} body acceleration PSD on {road_title(c.road, road_text)}, inner loop"
                     f" {c.inner}{note}")
            write_table(tmp / "psd.csv", {"frequency_hz": f, **{f"psd_body_accel_{PSD_CORNER}_{n}": c.psd["psd"][n]
                                                                for n in c.controllers}})
            written += list(OUTPUTS["random road"])
    return written
