"""A standard battery that rates controllers as a vehicle engineer would, and says which targets hold.

:func:`battery` lists the conditions (ISO 8608 random roads, 1 - cos bumps, potholes, kerb steps);
:func:`assess` runs every listed controller and the passive car of the same vehicle on every
condition through one inner loop, on the sweep's batched compiled path
(:func:`suspension.studies.sweep.run_chunk`: one call per run length, metrics streamed, nothing
recorded), and tabulates the scorecard metrics (:data:`SCORECARD_METRICS`, each taken from the
compiled accumulators of :mod:`suspension.simulation.metrics`) with each metric's ratio to passive;
:func:`evaluate_targets` judges the targets (:data:`TARGETS`) on those rows; :func:`write_assessment`
writes ``scorecard.csv``, ``scorecard.md``, ``scorecard.png`` and ``assess.json``, all or none.

The battery (:func:`battery`, ``quick=False``):

- ISO 8608 classes A-E at 10, 20 and 30 m/s, seeds 0, 1, 2; each run lasts
  ``max(10 s, 1000 m / speed)`` rounded up to a whole second (100 s at 10 m/s, 50 s at 20, 34 s
  at 30): 1 km of road (the band reaches 0.011 cycle/m, a 91 m wavelength: eleven of them) and at least 30 body-mode
  periods, so a controller's RMS ratio to the passive car on one seed scatters by 0.4-1 % and the
  mean over the three seeds is within about 0.5 % of the long-run value (on 200 m records the
  seeds scattered by 1.2-2.1 % and the three-seed mean of the tyre-load ratio read 1.029 where
  4 km records give 0.998; docs/assumptions.md, "Comparison"). The targets compare means over the
  three seeds. The road fades in over its first 20 m (its ``ramp_m``).
- 1 - cos bumps 5 m long of 1, 2, 3, 5, 7, 9, 12, 15 cm at 5, 10, 20 and 30 m/s, both tracks.
- potholes 3 and 5 cm deep, 0.6 m long, under the right wheels, and kerb steps up 4 and 8 cm
  (the road stays up), both tracks, at 5 and 15 m/s; each edge a 0.1 m half-cosine ramp.
- every bump, pothole and kerb starts 1 m ahead of the front axle and runs 4 s: the rear axle
  leaves the longest one (the 5 m bump at 5 m/s) after 1.2 s + wheelbase / 5 m/s, so the body has
  more than 2 s to settle inside the window.

``quick=True``: ISO B and D at 20 m/s (seed 0), a 2 and a 9 cm bump at 10 and 20 m/s, a 5 cm
pothole at 15 m/s and an 8 cm kerb at 5 m/s, each 3 s, for tests and a first
look (six conditions; its ISO rows are too short for stable RMS; the full battery is the one to judge by).

Passive is always run (first), even when not listed, so every ratio exists; a ratio whose passive
value is 0 is 1 where the controller's is 0 too and empty otherwise. The actuator's peak force and
mean power have no ratio (:data:`RATIO_METRICS`): the passive car's actuators push nothing.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from suspension.exceptions import ParameterError, ParameterTypeError, SimulationError
from suspension.model.params import CORNERS, Config
from suspension.outputs import atomic_dir, to_json, write_table
from suspension.registry import INNER
from suspension.simulation.names import is_metric
from suspension.simulation.names import unit as _unit
from suspension.validation import check_number, check_path, check_type, short_repr

if TYPE_CHECKING:  # annotations only
    from suspension.design import DesignCache, HinfSpec

__all__ = ["Condition", "battery", "Assessment", "assess", "scorecard_metrics", "ratio", "Verdict", "TARGETS",
           "evaluate_targets", "write_assessment", "scorecard_markdown", "plot_scorecard", "SCORECARD_METRICS",
           "RATIO_METRICS", "CONDITION_COLUMNS", "OUTPUTS",
           "DEFAULT_INNER"]

#: What :func:`write_assessment` writes.
OUTPUTS = ("scorecard.csv", "scorecard.md", "scorecard.png", "assess.json")
#: The inner loop of ``assess`` when none is given: the targets are stated through ARC.
DEFAULT_INNER = "arc"

ISO_CLASSES = ("A", "B", "C", "D", "E")
ISO_SPEEDS_MPS = (10.0, 20.0, 30.0)
ISO_SEEDS = (0, 1, 2)
ISO_MIN_LENGTH_M = 1000.0  # the ratio's seed scatter below ~1 % (module docstring)
ISO_MIN_DURATION_S = 10.0
BUMP_HEIGHTS_M = (0.01, 0.02, 0.03, 0.05, 0.07, 0.09, 0.12, 0.15)
BUMP_SPEEDS_MPS = (5.0, 10.0, 20.0, 30.0)
BUMP_LENGTH_M = 5.0  # the paper's bumps (mild, malevolent) are 5 m long
POTHOLE_DEPTHS_M = (0.03, 0.05)
POTHOLE_LENGTH_M = 0.6
KERB_HEIGHTS_M = (0.04, 0.08)
EDGE_RAMP_M = 0.1  # resolved by >= 5 RK4 road steps up to 16 m/s at dt = 1 ms
EVENT_SPEEDS_MPS = (5.0, 15.0)
FEATURE_START_M = 1.0
EVENT_DURATION_S = 4.0
QUICK_DURATION_S = 3.0

#: The condition columns of a scorecard row, in order.
CONDITION_COLUMNS = ("condition", "kind", "road_class", "height_m", "speed_mps", "seed", "duration_s", "road")

#: The scorecard's metrics: name -> (unit, what it is). Each is a metric of ``metrics.json`` or named
#: from them by a rule of :mod:`suspension.simulation.names` (``<metric>_max``: the worst corner;
#: ``_over_rattle_limit``, ``_per_s``), whose table gives its unit; a ratio column is
#: ``<metric>_ratio_to_passive`` (unit ``-``).
_SCORECARD_WHAT: dict[str, str] = {
    "wk_rms_body_accel_max": "ISO 2631-1 Wk-weighted RMS body acceleration, worst corner",
    "vdv_body_accel_max": "ISO 2631-1 vibration dose value (Wk), worst corner",
    "peak_body_accel_max": "peak body acceleration, worst corner",
    "rms_body_accel_max": "RMS body acceleration, worst corner",
    "dynamic_tyre_load_ratio_max": "RMS dynamic tyre load over static, worst wheel",
    "peak_dynamic_tyre_load_ratio_max": "peak |dynamic tyre load| over static, worst wheel",
    "time_tyre_off_s_max": "time off the ground, the longest of the four wheels",
    "rms_deflection_max_over_rattle_limit": "RMS suspension travel over the rattle limit, worst corner",
    "peak_deflection_ratio_max": "peak suspension travel over the rattle limit, worst corner",
    "bumpstop_contacts_total": "bump-stop contacts (|travel| past the rattle limit), all corners",
    "peak_force_max": "actuator peak force, worst corner",
    "actuator_energy_j_total_per_s": "actuator mean mechanical power |F v|, four actuators together",
}
SCORECARD_METRICS: dict[str, tuple[str, str]] = {k: (_unit(k), what) for k, what in _SCORECARD_WHAT.items()}
#: The metrics with a ratio to passive: all but the actuator's, since the passive car's actuators
#: push nothing (0 N, or the 1e-10 N a hydraulic actuator leaks at zero command): no ratio to it says anything.
RATIO_METRICS = tuple(k for k in SCORECARD_METRICS if k not in ("peak_force_max", "actuator_energy_j_total_per_s"))
_WORST_CORNER = {"wk_rms_body_accel_max": "wk_rms_body_accel", "vdv_body_accel_max": "vdv_body_accel",
                 "peak_body_accel_max": "peak_body_accel", "rms_body_accel_max": "rms_body_accel",
                 "dynamic_tyre_load_ratio_max": "dynamic_tyre_load_ratio",
                 "peak_dynamic_tyre_load_ratio_max": "peak_dynamic_tyre_load_ratio",
                 "time_tyre_off_s_max": "time_tyre_off_s", "peak_deflection_ratio_max": "peak_deflection_ratio",
                 "peak_force_max": "peak_force"}
_EVENTS = ("bump", "pothole", "kerb")
_KINDS = ("iso8608", *_EVENTS)


@dataclass(frozen=True)
class Condition:
    """One road condition of the battery.

    Attributes
    ----------
    kind : str
        ``"iso8608"``, ``"bump"`` (1 - cos, 5 m long), ``"pothole"`` (under the right wheels) or
        ``"kerb"`` (a step up that stays up).
    speed_mps : float
        Forward speed (m/s).
    duration_s : float
        Simulated time (s).
    road_class : str or None
        ISO 8608 class (``iso8608`` only).
    seed : int or None
        Seed of the random road (``iso8608`` only).
    height_m : float or None
        Bump crest, pothole depth or kerb rise (m, > 0); ``None`` for a random road.

    Examples
    --------
    >>> c = Condition("pothole", 15.0, 4.0, height_m=0.05)
    >>> c.label, c.road
    ('pothole 5 cm @ 15 m/s', 'step:height_m=-0.05,start_m=1,length_m=0.6,ramp_m=0.1,side=right')
    """

    kind: str
    speed_mps: float
    duration_s: float
    road_class: str | None = None
    seed: int | None = None
    height_m: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in _KINDS:
            raise ParameterError(f"Condition.kind = {self.kind!r}: allowed {', '.join(_KINDS)}")
        check_number("Condition.speed_mps", self.speed_mps, lo=0.0, unit="m/s", whole=True)
        check_number("Condition.duration_s", self.duration_s, lo=0.0, unit="s", whole=True)
        if self.kind == "iso8608":
            if self.road_class is None or self.seed is None or self.height_m is not None:
                raise ParameterError("Condition: an iso8608 condition takes road_class and seed, no height_m")
        elif self.height_m is None or self.road_class is not None or self.seed is not None:
            raise ParameterError(f"Condition: a {self.kind} condition takes height_m, no road_class or seed")
        else:
            check_number("Condition.height_m", self.height_m, lo=0.0, unit="m", whole=True)

    @property
    def group(self) -> str:
        """The condition without its seed: ``"iso8608 C @ 20 m/s"``, or the label of an event."""
        if self.kind == "iso8608":
            return f"ISO {self.road_class} @ {self.speed_mps:g} m/s"
        return self.label

    @property
    def label(self) -> str:
        """A short readable name: ``"ISO C @ 20 m/s seed 1"``, ``"bump 5 cm @ 10 m/s"``."""
        if self.kind == "iso8608":
            return f"{self.group} seed {self.seed}"
        return f"{self.kind} {100 * self.height_m:g} cm @ {self.speed_mps:g} m/s"

    @property
    def road(self) -> str:
        """The road as ``suspension compare --road`` takes it (with ``--speed``, ``--seed``, ``--duration``)."""
        if self.kind == "iso8608":
            return f"iso8608:{self.road_class}"
        if self.kind == "bump":
            return f"bump:height_m={self.height_m:g},length_m={BUMP_LENGTH_M:g},start_m={FEATURE_START_M:g}"
        if self.kind == "pothole":
            return (f"step:height_m={-self.height_m:g},start_m={FEATURE_START_M:g},length_m={POTHOLE_LENGTH_M:g},"
                    f"ramp_m={EDGE_RAMP_M:g},side=right")
        return f"step:height_m={self.height_m:g},start_m={FEATURE_START_M:g},length_m=0,ramp_m={EDGE_RAMP_M:g}"

    def road_fields(self) -> dict[str, Any]:
        """The road as a study's ``road.<field>`` entries (:func:`suspension.studies.study.make_road`).

        Returns
        -------
        dict
            ``road.kind`` and that kind's fields, ``road.speed_mps`` included.
        """
        if self.kind == "iso8608":
            return {"road.kind": "iso8608", "road.road_class": self.road_class, "road.seed": self.seed,
                    "road.speed_mps": self.speed_mps}
        if self.kind == "bump":
            return {"road.kind": "bump", "road.height_m": self.height_m, "road.length_m": BUMP_LENGTH_M,
                    "road.start_m": FEATURE_START_M, "road.speed_mps": self.speed_mps}
        depth = -self.height_m if self.kind == "pothole" else self.height_m
        return {"road.kind": "step", "road.height_m": depth, "road.start_m": FEATURE_START_M,
                "road.length_m": POTHOLE_LENGTH_M if self.kind == "pothole" else 0.0, "road.ramp_m": EDGE_RAMP_M,
                "road.side": "right" if self.kind == "pothole" else "both", "road.speed_mps": self.speed_mps}

    def columns(self) -> dict[str, Any]:
        """The condition's columns of a scorecard row.

        Returns
        -------
        dict
            :data:`CONDITION_COLUMNS` by name (``None`` where a column does not apply).
        """
        return {"condition": self.label, "kind": self.kind, "road_class": self.road_class, "height_m": self.height_m,
                "speed_mps": self.speed_mps, "seed": self.seed, "duration_s": self.duration_s, "road": self.road}


def battery(quick: bool = False) -> list[Condition]:
    """The battery's conditions, in order: random roads, bumps, potholes, kerbs (see the module's text).

    Parameters
    ----------
    quick : bool
        ``True``: seven short conditions (for tests and a first look), not the full battery.

    Returns
    -------
    list of Condition

    Raises
    ------
    ParameterTypeError
        ``quick`` not a bool.

    Examples
    --------
    >>> full = battery()
    >>> len(full), sum(c.kind == "iso8608" for c in full), [c.duration_s for c in full[:3]]
    (85, 45, [100.0, 100.0, 100.0])
    >>> [c.label for c in battery(quick=True)][:3]
    ['ISO B @ 20 m/s seed 0', 'ISO D @ 20 m/s seed 0', 'bump 2 cm @ 10 m/s']
    """
    if not isinstance(quick, bool):
        raise ParameterTypeError(f"quick = {short_repr(quick)}: must be True or False")
    if quick:
        d = QUICK_DURATION_S
        return [Condition("iso8608", 20.0, d, road_class="B", seed=0), Condition("iso8608", 20.0, d, road_class="D",
                                                                                  seed=0),
                Condition("bump", 10.0, d, height_m=0.02), Condition("bump", 20.0, d, height_m=0.09),
                Condition("pothole", 15.0, d, height_m=0.05), Condition("kerb", 5.0, d, height_m=0.08)]
    out = [Condition("iso8608", v, max(ISO_MIN_DURATION_S, float(math.ceil(ISO_MIN_LENGTH_M / v))),
                     road_class=k, seed=s)
           for k in ISO_CLASSES for v in ISO_SPEEDS_MPS for s in ISO_SEEDS]
    out += [Condition("bump", v, EVENT_DURATION_S, height_m=h) for h in BUMP_HEIGHTS_M for v in BUMP_SPEEDS_MPS]
    out += [Condition("pothole", v, EVENT_DURATION_S, height_m=h) for h in POTHOLE_DEPTHS_M for v in EVENT_SPEEDS_MPS]
    out += [Condition("kerb", v, EVENT_DURATION_S, height_m=h) for h in KERB_HEIGHTS_M for v in EVENT_SPEEDS_MPS]
    return out


def scorecard_metrics(m: Mapping[str, Any], duration_s: float) -> dict[str, Any]:
    """The scorecard metrics (:data:`SCORECARD_METRICS`) of one run's metric dict.

    Parameters
    ----------
    m : mapping
        A run's metrics as :func:`suspension.simulation.metrics.metrics` (or a sweep row) names them.
    duration_s : float
        The run's simulated time (s), for the mean power.

    Returns
    -------
    dict of str to float or int

    Raises
    ------
    ParameterError
        A metric missing from ``m``, or a bad ``duration_s``.

    Examples
    --------
    >>> from suspension import VehicleParams, preset
    >>> from suspension.simulation.engine import simulate
    >>> from suspension.simulation.metrics import metrics
    >>> s = scorecard_metrics(metrics(simulate(VehicleParams(), preset("malevolent"), duration_s=1.0)), 1.0)
    >>> s["bumpstop_contacts_total"] > 0, s["actuator_energy_j_total_per_s"]
    (True, 0.0)
    """
    if not isinstance(m, Mapping):
        raise ParameterTypeError(f"m = {short_repr(m)}: must be a mapping of metric name to value")
    check_number("duration_s", duration_s, lo=0.0, unit="s", whole=True)
    try:
        out: dict[str, Any] = {}
        for name in SCORECARD_METRICS:
            if name in _WORST_CORNER:
                out[name] = max(float(m[f"{_WORST_CORNER[name]}_{c}"]) for c in CORNERS)
        limit = float(m["rattle_limit_m"])
        out["rms_deflection_max_over_rattle_limit"] = max(float(m[f"rms_deflection_{c}"]) for c in CORNERS) / limit
        out["bumpstop_contacts_total"] = int(m["bumpstop_contacts_total"])
        out["actuator_energy_j_total_per_s"] = float(m["actuator_energy_j_total"]) / float(duration_s)
    except KeyError as exc:
        raise ParameterError(f"m: no metric {exc.args[0]!r} (a run's metrics, as metrics.metrics names them)") from None
    return {k: out[k] for k in SCORECARD_METRICS}


def ratio(value: float, passive: float) -> float | None:
    """``value / passive``; where passive is 0: 1.0 if ``value`` is 0 too, else ``None`` (no ratio).

    Parameters
    ----------
    value, passive : float
        A controller's metric and the passive car's, same condition.

    Returns
    -------
    float or None

    Raises
    ------
    ParameterError
        Either not a finite number.

    Examples
    --------
    >>> ratio(0.4, 0.5), ratio(0, 0), ratio(2, 0) is None
    (0.8, 1.0, True)
    """
    check_number("value", value)
    check_number("passive", passive)
    if passive == 0:
        return 1.0 if value == 0 else None
    return float(value) / float(passive)


@dataclass(frozen=True)
class Verdict:
    """One target judged for one controller.

    Attributes
    ----------
    target : str
        ``"T1"`` ... ``"T8"`` (:data:`TARGETS`).
    text : str
        What the target asks.
    controller : str
        The controller judged (against the passive car of the same vehicle).
    status : str
        ``"held"``, ``"failed"`` or ``"not evaluated"`` (the battery has no condition it covers).
    worst : str or None
        The condition (group) nearest to failing, or failing by most.
    value, limit : float or None
        The number at ``worst`` and the target's limit there (a ratio, a count or seconds).
    quantity : str or None
        What ``value`` is (``"Wk RMS / passive"``, ``"contacts"``, ...).
    failures : int
        Conditions (groups) that fail.
    checked : int
        Conditions (groups) checked.
    """

    target: str
    text: str
    controller: str
    status: str
    worst: str | None = None
    value: float | None = None
    limit: float | None = None
    quantity: str | None = None
    failures: int = 0
    checked: int = 0

    def to_dict(self) -> dict[str, Any]:
        """Every field by name (for ``assess.json``).

        Returns
        -------
        dict
        """
        return {k: getattr(self, k) for k in self.__dataclass_fields__}

    @property
    def summary(self) -> str:
        """One line: ``"T1 failed: worst ISO D @ 30 m/s, Wk RMS / passive 0.93 (limit 0.8), 4 of 12 fail"``."""
        if self.status == "not evaluated":
            return f"{self.target} not evaluated: no condition of this battery is covered"
        return (f"{self.target} {self.status}: worst {self.worst}, {self.quantity} {_num(self.value)} (limit"
                f" {_num(self.limit)}), {self.failures} of {self.checked} fail")


#: The targets (issue 18), against the passive car of the same vehicle through the chosen inner
#: loop; on random roads each class and speed is judged on the means over the seeds.
TARGETS: dict[str, str] = {
    "T1": "ISO 8608 A-D at 10-30 m/s: Wk RMS <= 0.8 x passive",
    "T2": "ISO 8608 A-D at 10-30 m/s: RMS dynamic tyre load <= 1.0 x passive",
    "T3": "ISO 8608 A-D at 10-30 m/s: no bump-stop contact where passive has none",
    "T4": "ISO 8608 D-E: no more bump-stop contacts than passive, and Wk RMS <= 1.0 x passive",
    "T5": "bumps of 1-3 cm: RMS body acceleration <= 0.3 x passive",
    "T6": "every bump, pothole and kerb: RMS and peak body acceleration <= passive's",
    "T7": "every bump, pothole and kerb: no wheel off the ground longer than the passive car's",
    "T8": "every bump, pothole and kerb up to 12 cm at <= 20 m/s: no bump-stop contact",
}
_TOL = 1e-9  # equal within rounding counts as "no worse"


def _num(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, int) or (isinstance(v, float) and v.is_integer() and abs(v) < 1e6):
        return f"{v:g}"
    return f"{v:.3g}"


def _groups(rows: Sequence[Mapping[str, Any]]) -> dict[tuple[str, str], dict[str, Any]]:
    """(controller, condition group) -> the group's condition columns and the seed means of its metrics."""
    acc: dict[tuple[str, str], dict[str, Any]] = {}
    for r in rows:
        if r["kind"] == "iso8608":
            group = f"ISO {r['road_class']} @ {float(r['speed_mps']):g} m/s"
        else:
            group = f"{r['kind']} {100 * float(r['height_m']):g} cm @ {float(r['speed_mps']):g} m/s"
        g = acc.setdefault((r["controller"], group), {"group": group, "kind": r["kind"],
                                                      "road_class": r.get("road_class"), "height_m": r.get("height_m"),
                                                      "speed_mps": float(r["speed_mps"]), "n": 0, "sum": {}})
        g["n"] += 1
        for k in SCORECARD_METRICS:
            if k in r and r[k] is not None:
                g["sum"][k] = g["sum"].get(k, 0.0) + float(r[k])
    for g in acc.values():
        g["mean"] = {k: v / g["n"] for k, v in g["sum"].items()}
    return acc


def evaluate_targets(rows: Sequence[Mapping[str, Any]], controllers: Sequence[str] | None = None) -> list[Verdict]:
    """Judge every target of :data:`TARGETS` for every controller but passive.

    Parameters
    ----------
    rows : sequence of mapping
        Scorecard rows (:attr:`Assessment.rows`, or rows built by hand): ``controller``, ``kind``,
        ``road_class``, ``height_m``, ``speed_mps`` and the :data:`SCORECARD_METRICS` the targets
        read; passive's rows must be among them.
    controllers : sequence of str, optional
        The controllers to judge; default every one in ``rows`` but passive.

    Returns
    -------
    list of Verdict
        Per controller, T1 ... T8 in order.

    Raises
    ------
    ParameterError
        A row that is not a mapping or lacks a column, or a condition with no passive row.

    Examples
    --------
    >>> base = {"kind": "bump", "road_class": None, "height_m": 0.02, "speed_mps": 10.0,
    ...         "rms_body_accel_max": 1.0, "peak_body_accel_max": 2.0, "time_tyre_off_s_max": 0.0,
    ...         "bumpstop_contacts_total": 0}
    >>> rows = [{**base, "controller": "passive"}, {**base, "controller": "x", "rms_body_accel_max": 0.2}]
    >>> [v.status for v in evaluate_targets(rows) if v.target in ("T1", "T5", "T6")]
    ['not evaluated', 'held', 'held']
    """
    if not isinstance(rows, Sequence) or isinstance(rows, (str, bytes)):
        raise ParameterTypeError(f"rows = {short_repr(rows)}: must be a sequence of scorecard rows (mappings)")
    for i, r in enumerate(rows):
        if not isinstance(r, Mapping):
            raise ParameterTypeError(f"rows[{i}] = {short_repr(r)}: must be a mapping (a scorecard row)")
        for k in ("controller", "kind", "speed_mps"):
            if k not in r:
                raise ParameterError(f"rows[{i}]: no column {k!r}")
    groups = _groups(rows)
    passive = {g: v for (c, g), v in groups.items() if c == "passive"}
    names = list(dict.fromkeys(r["controller"] for r in rows if r["controller"] != "passive")) \
        if controllers is None else list(controllers)
    for (c, g) in groups:
        if c in names and g not in passive:
            raise ParameterError(f"rows: {g} has a {c} row and no passive row; passive is the reference")
    out = []
    for name in names:
        mine = {g: v for (c, g), v in groups.items() if c == name}
        for target, text in TARGETS.items():
            items = _items(target, mine, passive)
            out.append(_verdict(target, text, name, items))
    return out


def _metric(g: Mapping[str, Any], k: str) -> float:
    try:
        return g["mean"][k]
    except KeyError:
        raise ParameterError(f"rows: {g['group']} has no {k!r} (a metric the targets need)") from None


def _items(target: str, mine: Mapping[str, Any], passive: Mapping[str, Any]) -> list[tuple[str, str, float, float]]:
    """(condition group, quantity, value, limit) of every check of ``target``; a check holds when value <= limit."""
    items = []
    for gname, g in mine.items():
        p = passive[gname]
        iso, ev = g["kind"] == "iso8608", g["kind"] in _EVENTS

        def rel(k: str, lim: float, what: str, _g=g, _p=p, _n=gname) -> None:
            r = ratio(_metric(_g, k), _metric(_p, k))
            items.append((_n, f"{what} / passive", math.inf if r is None else r, lim))

        if target in ("T1", "T2", "T3") and iso and g["road_class"] in ("A", "B", "C", "D"):
            if target == "T1":
                rel("wk_rms_body_accel_max", 0.8, "Wk RMS")
            elif target == "T2":
                rel("dynamic_tyre_load_ratio_max", 1.0, "RMS dynamic tyre load")
            elif _metric(p, "bumpstop_contacts_total") == 0:
                items.append((gname, "contacts (mean over seeds)", _metric(g, "bumpstop_contacts_total"), 0.0))
        elif target == "T4" and iso and g["road_class"] in ("D", "E"):
            items.append((gname, "contacts (mean over seeds; limit: passive's)", _metric(g, "bumpstop_contacts_total"),
                          _metric(p, "bumpstop_contacts_total")))
            rel("wk_rms_body_accel_max", 1.0, "Wk RMS")
        elif target == "T5" and g["kind"] == "bump" and float(g["height_m"]) <= 0.03 + _TOL:
            rel("rms_body_accel_max", 0.3, "RMS body accel")
        elif target == "T6" and ev:
            rel("rms_body_accel_max", 1.0, "RMS body accel")
            rel("peak_body_accel_max", 1.0, "peak body accel")
        elif target == "T7" and ev:
            items.append((gname, "longest time off the ground, s (limit: passive's)", _metric(g, "time_tyre_off_s_max"),
                          _metric(p, "time_tyre_off_s_max")))
        elif target == "T8" and ev and float(g["height_m"]) <= 0.12 + _TOL and g["speed_mps"] <= 20.0 + _TOL:
            items.append((gname, "contacts", _metric(g, "bumpstop_contacts_total"), 0.0))
    return items


def _verdict(target: str, text: str, name: str, items: list[tuple[str, str, float, float]]) -> Verdict:
    if not items:
        return Verdict(target, text, name, "not evaluated")

    def excess(it: tuple[str, str, float, float]) -> float:  # how far past (or short of) the limit
        _, _, v, lim = it
        return (v - lim) / max(abs(lim), 1.0) if math.isfinite(v) else math.inf

    fails = [it for it in items if not it[2] <= it[3] + _TOL]
    worst = max(fails or items, key=excess)
    value = None if not math.isfinite(worst[2]) else float(worst[2])
    return Verdict(target, text, name, "failed" if fails else "held", worst[0], value, float(worst[3]), worst[1],
                   len({it[0] for it in fails}), len({it[0] for it in items}))


@dataclass(frozen=True)
class Assessment:
    """What :func:`assess` returns.

    Attributes
    ----------
    controllers : tuple of str
        Passive first, then the others as listed.
    inner : str
        The inner loop of every run.
    dt_s : float
        RK4 step (s).
    quick : bool
        The quick battery was run.
    conditions : tuple of Condition
    rows : list of dict
        One per condition and controller, in battery order: :data:`CONDITION_COLUMNS`,
        ``controller``, every :data:`SCORECARD_METRICS` metric and ``<metric>_ratio_to_passive`` of
        each of :data:`RATIO_METRICS`.
    metrics : list of dict
        Every metric of each row's run, as its ``metrics.json`` and a sweep row hold them, aligned
        with ``rows``.
    verdicts : list of Verdict
        :func:`evaluate_targets` of ``rows``.
    controller_objects : dict
        Name -> the controller that ran (its design, if any).
    cpu_s : float
        CPU time (s) of this process's runs.
    """

    controllers: tuple[str, ...]
    inner: str
    dt_s: float
    quick: bool
    conditions: tuple[Condition, ...]
    rows: list[dict[str, Any]]
    metrics: list[dict[str, Any]]
    verdicts: list[Verdict]
    controller_objects: dict[str, Any] = field(repr=False)
    cpu_s: float = 0.0


def _scenario(cfg: Config, name: str, inner: str, cond: Condition) -> dict[str, Any]:
    """A study scenario (flat dict) of ``cond`` on ``cfg`` for controller ``name``."""
    from suspension.studies.study import RESEARCH_KEY

    s: dict[str, Any] = {"controller": name, "inner": inner}
    for sec in ("vehicle", "actuator", "arc"):
        s.update({f"{sec}.{k}": v for k, v in getattr(cfg, sec).to_dict().items()})
    if cfg.research.allow_implausible:
        s[RESEARCH_KEY] = True  # split_config lets the records and the road through, as a sweep's
    s.update(cond.road_fields())
    return s


def assess(cfg: Config, controllers: str | Sequence[str], inner: str = DEFAULT_INNER, *, quick: bool = False,
           conditions: Sequence[Condition] | None = None, dt_s: float = 1e-3, design_path: str | Path | None = None,
           preset: str | None = None, cache: DesignCache | None = None,
           on_solve: Callable[[HinfSpec], None] | None = None,
           progress: Callable[[int, int], None] | None = None,
           option_names: Mapping[str, str] | None = None) -> Assessment:
    """Run the battery for every controller and the passive car; tabulate the scorecard; judge the targets.

    Everything is checked before the first design is loaded and the first run: the list, ``inner``,
    ``dt_s``, and every condition's road against its run and RK4's step limit
    (:func:`suspension.simulation.engine.validate_batch`). The runs go through
    :func:`suspension.studies.sweep.run_chunk` (the sweep's batched compiled path, ``record=False``):
    one call per run length holding every controller and condition of that length.

    Parameters
    ----------
    cfg : Config
        The vehicle, actuator and ARC values; the designs are for ``cfg.vehicle``.
    controllers : str or sequence of str
        ``"passive,fuzzy-hinf"`` or names (:data:`suspension.registry.CONTROLLERS`), each
        ``[LABEL=]NAME[@PRESET|@DESIGN.json]`` as for :func:`suspension.studies.compare.compare`
        (``"paper=fuzzy-hinf@paper,fuzzy-hinf"``: two designs under their labels); passive is added
        first when not listed.
    inner : str
        One of :data:`suspension.registry.INNER` (default ``arc``).
    quick : bool
        The quick battery (:func:`battery`); ignored when ``conditions`` is given.
    conditions : sequence of Condition, optional
        Your own conditions instead of :func:`battery`'s.
    dt_s : float
        RK4 step (s), at most 0.004 (the ISO 2631-1 weighting).
    design_path, preset, cache, on_solve
        Where the design controllers' designs come from, as for
        :func:`suspension.studies.compare.build_controllers`; without ``cache`` (and no
        ``design_path``) the cache of ``$SUSPENSION_CACHE`` (:meth:`DesignCache.from_environment`).
    progress : callable, optional
        Called with (conditions done, conditions in all) after each call.
    option_names : mapping of str to str, optional
        How messages name ``controllers``, ``design_path``, ``preset`` (the CLI passes its flags).

    Returns
    -------
    Assessment

    Raises
    ------
    ParameterError
        A bad input, before any run.
    SimulationError
        A run that did not reach its end (the message names the condition and controller).

    Examples
    --------
    >>> a = assess(Config(), "lqr", "ideal", conditions=[Condition("bump", 10.0, 1.0, height_m=0.03)])
    >>> a.controllers, [r["controller"] for r in a.rows], a.rows[0]["rms_body_accel_max_ratio_to_passive"]
    (('passive', 'lqr'), ['passive', 'lqr'], 1.0)
    """
    import time

    from suspension.registry import make_inner
    from suspension.scenario import ControllerChoice, parse_controller_choices
    from suspension.simulation.engine import validate_batch
    from suspension.simulation.metrics import check_sample_rate, wk_sos
    from suspension.studies.compare import build_controllers
    from suspension.studies.study import make_road, split_config
    from suspension.studies.sweep import ChunkTask, run_chunk

    o_ctrl = (option_names or {}).get("controllers", "controllers")
    check_type("cfg", cfg, Config, "a suspension.model.params.Config")
    choices = parse_controller_choices(controllers, o_ctrl)  # [LABEL=]NAME[@PRESET|@FILE], as compare's
    choices = (next((c for c in choices if c.label == "passive"), ControllerChoice("passive")),
               *(c for c in choices if c.label != "passive"))
    names = tuple(c.label for c in choices)
    if inner not in INNER:
        raise ParameterError(f"inner = {inner!r}: unknown; allowed: {', '.join(INNER)}")
    check_sample_rate(dt_s, "dt_s")
    conds = tuple(battery(quick) if conditions is None else conditions)
    if not conds or not all(isinstance(c, Condition) for c in conds):
        raise ParameterError(f"conditions = {short_repr(conditions)}: must be one or more Condition")
    wheelbase_inner = make_inner(inner, cfg)
    for c in conds:
        try:
            sc = _scenario(cfg, "passive", inner, c)
            _, spec = split_config(sc)
            validate_batch(cfg.vehicle, make_road(spec), wheelbase_inner, duration_s=c.duration_s, dt_s=dt_s)
        except ParameterError as exc:
            raise ParameterError(f"condition {c.label}: {exc}") from None
    if cache is None and any(c.takes_design and c.design_path is None for c in choices):
        from suspension.design import DesignCache

        cache = DesignCache.from_environment()  # as a sweep does: a preset design solved once and kept
    objects = build_controllers(cfg, choices, design_path=design_path, preset=preset, cache=cache, on_solve=on_solve,
                                option_names=option_names)
    # the fused driver's passive car is the zero gain (None), exactly zero force, as a sweep runs it
    fused = {n: (None if n == "passive" else objects[n]) for n in names}
    sos = wk_sos(dt_s)
    by_length: dict[float, list[int]] = {}
    for i, c in enumerate(conds):
        by_length.setdefault(float(c.duration_s), []).append(i)
    got: dict[tuple[int, str], dict[str, Any]] = {}
    done = 0
    t0 = time.process_time()
    for k, (duration, idx) in enumerate(by_length.items()):
        items = tuple((j, _scenario(cfg, n, inner, conds[i])) for j, (i, n) in
                      enumerate((i, n) for i in idx for n in names))
        task = ChunkTask(k, duration, dt_s, {}, items, fused, True, sos)
        rows = run_chunk(task)
        for (_, s), row in zip(items, rows, strict=True):
            i = idx[row["scenario"] // len(names)]
            if row["status"] != "ok":
                raise SimulationError(f"{s['controller']} on {conds[i].label}: {row['status']}; no metrics")
            got[(i, s["controller"])] = row
        done += len(idx)
        if progress is not None:
            progress(done, len(conds))
    cpu = time.process_time() - t0
    out_rows, out_metrics = [], []
    for i, c in enumerate(conds):
        ref = scorecard_metrics(got[(i, "passive")], c.duration_s)
        for n in names:
            m = got[(i, n)]
            sc = scorecard_metrics(m, c.duration_s)
            row = {**c.columns(), "controller": n, **sc}
            row.update({f"{k}_ratio_to_passive": ratio(sc[k], ref[k]) for k in RATIO_METRICS})
            out_rows.append(row)
            out_metrics.append({k: v for k, v in m.items() if is_metric(k)})  # every metric of the run
    return Assessment(names, inner, float(dt_s), bool(quick) and conditions is None, conds, out_rows, out_metrics,
                      evaluate_targets(out_rows, names[1:]), objects, cpu)


# ============================================================================ reports
_KIND_TITLES = {"iso8608": "Random roads (ISO 8608; means over the seeds)", "bump": "1 - cos bumps (5 m long)",
                "pothole": "Potholes (0.6 m long, right wheels)", "kerb": "Kerb steps (up, both tracks)"}
#: The ratio columns of scorecard.md, with their headings.
_MD_RATIOS = (("wk_rms_body_accel_max", "Wk RMS"), ("vdv_body_accel_max", "VDV"),
              ("rms_body_accel_max", "RMS acc"), ("peak_body_accel_max", "peak acc"),
              ("dynamic_tyre_load_ratio_max", "RMS tyre"), ("peak_dynamic_tyre_load_ratio_max", "peak tyre"),
              ("rms_deflection_max_over_rattle_limit", "RMS travel"), ("peak_deflection_ratio_max", "peak travel"))


def _group_table(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One entry per (condition group, controller) in battery order: the seed means and ratios of means."""
    groups = _groups(rows)
    out = []
    for (c, g), v in groups.items():
        p = groups[("passive", g)]
        out.append({"group": g, "kind": v["kind"], "controller": c, "mean": v["mean"], "passive": p["mean"],
                    "ratio": {k: ratio(v["mean"][k], p["mean"][k]) for k in RATIO_METRICS if k in v["mean"]},
                    "n": v["n"]})
    return out


def scorecard_markdown(a: Assessment, heading: str | None = None) -> str:
    """``scorecard.md``: the targets' verdicts, then per condition group and controller the ratios to passive.

    Parameters
    ----------
    a : Assessment
    heading : str, optional
        A line under the title (the CLI: the vehicle and the design).

    Returns
    -------
    str
        Markdown.

    Raises
    ------
    ParameterTypeError
        ``a`` not an Assessment.

    Examples
    --------
    >>> a = assess(Config(), "lqr", "ideal", conditions=[Condition("bump", 10.0, 1.0, height_m=0.03)])
    >>> text = scorecard_markdown(a)
    >>> "## Targets" in text and "| bump 3 cm @ 10 m/s | lqr |" in text
    True
    """
    check_type("a", a, Assessment, "an Assessment (what assess returns)")
    others = [n for n in a.controllers if n != "passive"]
    lines = [f"# Scorecard: {', '.join(others) or 'passive'} against passive, inner loop {a.inner}", ""]
    if heading:
        lines += [heading, ""]
    lines += [f"{'Quick' if a.quick else 'Full'} battery: {len(a.conditions)} conditions, RK4 step"
              f" {a.dt_s:g} s. A ratio is the controller's metric over the passive car's on the same condition"
              " (random roads: the means over the seeds); per-corner metrics are the worst corner. Each"
              " condition reruns with `suspension compare --road ROAD --speed V [--seed S] --duration D`"
              " (scorecard.csv's road, speed_mps, seed, duration_s).", "", "## Targets", ""]
    if not others:
        lines += ["No controller besides passive: nothing to judge.", ""]
    else:
        lines += ["| target | what | " + " | ".join(others) + " |", "|---|---|" + "---|" * len(others)]
        for t, text in TARGETS.items():
            cells = []
            for n in others:
                v = next(x for x in a.verdicts if x.target == t and x.controller == n)
                if v.status == "not evaluated":
                    cells.append("not evaluated (no such condition)")
                else:
                    cells.append(f"**{v.status}**: worst {v.worst}, {v.quantity} {_num(v.value)} (limit"
                                 f" {_num(v.limit)}); {v.failures} of {v.checked} fail")
            lines.append(f"| {t} | {text} | " + " | ".join(cells) + " |")
        lines.append("")
    table = _group_table(a.rows)
    for kind, title in _KIND_TITLES.items():
        mine = [g for g in table if g["kind"] == kind and g["controller"] != "passive"]
        if not mine:
            continue
        lines += [f"## {title}", "", "Ratios to passive; passive's own Wk RMS (m/s²), contacts and time off"
                  " the ground (s) in brackets.", ""]
        head = ["condition", "controller", "passive Wk RMS", *(h for _, h in _MD_RATIOS), "contacts",
                "off ground s", "peak force N", "mean power W"]
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for g in mine:
            m, p, r = g["mean"], g["passive"], g["ratio"]
            cells = [g["group"], g["controller"], f"{p['wk_rms_body_accel_max']:.3g}",
                     *(_num(r.get(k)) for k, _ in _MD_RATIOS),
                     f"{_num(m['bumpstop_contacts_total'])} ({_num(p['bumpstop_contacts_total'])})",
                     f"{_num(m['time_tyre_off_s_max'])} ({_num(p['time_tyre_off_s_max'])})",
                     f"{m['peak_force_max']:.0f}", f"{m['actuator_energy_j_total_per_s']:.0f}"]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def _short(g: Mapping[str, Any]) -> str:
    """A condition group's tick label with its units: ``ISO B, 20 m/s``, ``pothole 5 cm, 15 m/s``."""
    return g["group"].replace(" @ ", ", ")


def plot_scorecard(a: Assessment, path: str | Path, title: str | None = None, note: str = "") -> Path:
    """``scorecard.png``: per condition group, each controller's ratios to passive with every target drawn in.

    Six panels over the battery's condition groups (random roads, bumps, potholes, kerbs, shaded):
    Wk RMS / passive (T1, T4); RMS and peak body acceleration / passive (T5, T6); RMS dynamic tyre
    load / passive (T2); peak travel over the rattle limit (passive too); bump-stop contacts (passive
    too; T3, T4, T8); the longest time a wheel is off the ground (passive too; T7). A target's limit
    is a red dashed line over the conditions it covers, labelled with its name; where the limit is
    passive's own value, a short red dash at each condition. The controllers sit side by side in
    each condition (no point hides another), and a line per controller under the title gives each
    target's verdict.

    Parameters
    ----------
    a : Assessment
    path : str or Path
        The PNG to write.
    title : str, optional
        The figure's title.
    note : str
        Added to the default title after the inner loop (:func:`~suspension.analysis.plots.config_note`).

    Returns
    -------
    Path

    Raises
    ------
    ParameterTypeError
        ``a`` not an Assessment.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> a = assess(Config(), "lqr", "ideal", conditions=[Condition("bump", 10.0, 1.0, height_m=0.03)])
    >>> plot_scorecard(a, pathlib.Path(tempfile.mkdtemp()) / "s.png").name
    's.png'
    """
    from suspension.analysis.plots import pyplot

    check_type("a", a, Assessment, "an Assessment (what assess returns)")
    check_path("path", path)
    plt = pyplot()
    fig = _scorecard_figure(plt, a, title, note)
    path = Path(path)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


#: The targets drawn in each panel of scorecard.png (every one of :data:`TARGETS` is drawn somewhere).
SCORECARD_PANEL_TARGETS = {"wk_rms_body_accel_max": ("T1", "T4"), "body": ("T5", "T6"),
                           "dynamic_tyre_load_ratio_max": ("T2",), "travel": (), "contacts": ("T3", "T4", "T8"),
                           "off": ("T7",)}
_TARGET_RED = "#c0392b"


def _scorecard_figure(plt: Any, a: Assessment, title: str | None, note: str = "") -> Any:
    """The figure of :func:`plot_scorecard`, not yet saved (tests read its axes)."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter

    from suspension.analysis.plots import controller_colours

    table = _group_table(a.rows)
    order = list(dict.fromkeys(g["group"] for g in table))
    kind = {g["group"]: g["kind"] for g in table}
    at = {g: i for i, g in enumerate(order)}
    colours = controller_colours(a.controllers)
    others = [n for n in a.controllers if n != "passive"]
    # side by side within a condition: passive first, then the others in the order listed
    width = min(0.7, 0.2 * len(a.controllers))
    dx = {n: (i - (len(a.controllers) - 1) / 2) * width / max(1, len(a.controllers) - 1)
          for i, n in enumerate(a.controllers)}
    panels = [("wk_rms_body_accel_max", "Wk RMS / passive"), ("body", "body accel / passive\n(o RMS, ^ peak)"),
              ("dynamic_tyre_load_ratio_max", "RMS dynamic tyre load\n/ passive"),
              ("travel", "peak travel /\nrattle limit"), ("contacts", "bump-stop contacts\n(mean over seeds)"),
              ("off", "longest time a wheel\nis off the ground, s")]
    fig, axes = plt.subplots(len(panels), 1, figsize=(max(10.0, 0.26 * len(order) + 3.0), 17.0), sharex=True)
    passive = {g["group"]: g for g in table if g["controller"] == "passive"}

    def x_of(g: Mapping[str, Any], n: str) -> float:
        return at[g["group"]] + dx[n]

    def span(ax: Any, pred: Callable[[str], bool], y: float, label: str) -> None:
        xs = [at[g] for g in order if pred(g)]
        if xs:
            ax.hlines(y, min(xs) - 0.45, max(xs) + 0.45, colors=_TARGET_RED, linestyles="--", lw=1.3, zorder=1)
            ax.annotate(label, (min(xs) - 0.45, y), xytext=(2, 3), textcoords="offset points", fontsize=7,
                        color=_TARGET_RED, fontweight="bold")

    def dashes(ax: Any, pred: Callable[[str], bool], value: Callable[[str], float], label: str) -> None:
        xs = [g for g in order if pred(g)]
        for g in xs:
            ax.hlines(value(g), at[g] - 0.45, at[g] + 0.45, colors=_TARGET_RED, linestyles="--", lw=1.3, zorder=1)
        if xs:
            ax.annotate(label, (at[xs[0]] - 0.45, value(xs[0])), xytext=(2, 3), textcoords="offset points",
                        fontsize=7, color=_TARGET_RED, fontweight="bold")

    iso_ad = lambda g: kind[g] == "iso8608" and g.split()[1] in "ABCD"  # noqa: E731
    iso_de = lambda g: kind[g] == "iso8608" and g.split()[1] in "DE"  # noqa: E731
    event = lambda g: kind[g] in _EVENTS  # noqa: E731
    small = lambda g: kind[g] == "bump" and float(g.split()[1]) <= 3  # noqa: E731

    where = {g: v for (c, g), v in _groups(a.rows).items() if c == "passive"}  # height and speed of each group

    def t8(g: str) -> bool:
        grp = where[g]
        return event(g) and float(grp["height_m"]) <= 0.12 + _TOL and grp["speed_mps"] <= 20.0 + _TOL

    def t3(g: str) -> bool:
        return iso_ad(g) and passive[g]["mean"]["bumpstop_contacts_total"] == 0

    for ax, (key, ylabel) in zip(axes, panels, strict=True):
        ax.set_ylabel(ylabel, fontsize=9)
        ax.grid(True, axis="y", alpha=0.3)
        drawn = others + (["passive"] if key in ("travel", "contacts", "off") else [])
        for n in drawn:
            mine = [g for g in table if g["controller"] == n]
            ref = n == "passive"
            kw = dict(color=colours[n], ms=6 if ref else 5, ls="", mfc="none" if ref else None)
            if key in ("wk_rms_body_accel_max", "dynamic_tyre_load_ratio_max"):
                pts = [(x_of(g, n), g["ratio"][key]) for g in mine if g["ratio"].get(key) is not None]
                if pts:
                    ax.plot(*zip(*pts, strict=True), marker="o", **kw)
            elif key == "body":
                for k, mk in (("rms_body_accel_max", "o"), ("peak_body_accel_max", "^")):
                    pts = [(x_of(g, n), g["ratio"][k]) for g in mine if g["ratio"].get(k) is not None]
                    if pts:
                        ax.plot(*zip(*pts, strict=True), marker=mk, **kw)
            else:
                k = {"travel": "peak_deflection_ratio_max", "contacts": "bumpstop_contacts_total",
                     "off": "time_tyre_off_s_max"}[key]
                ax.plot([x_of(g, n) for g in mine], [g["mean"][k] for g in mine], marker="s" if ref else "o", **kw)
        if key == "travel":
            ax.margins(y=0.1)
            ax.axhline(1.0, color="#7f7f7f", lw=0.8)
            ax.annotate("rattle limit: a contact above", (len(order) - 0.5, 1.0), xytext=(-2, 3),
                        textcoords="offset points", ha="right", fontsize=7, color="#7f7f7f")
        elif key == "contacts":
            # linear to 1, logarithmic above: labelled ticks 0, 1, 2, 5, 10, 20 ..., the top point off the frame
            ax.set_yscale("symlog", linthresh=1.0)
            ys = [float(y) for ln in ax.get_lines() for y in ln.get_ydata() if math.isfinite(float(y))]
            top = max(2.0, *ys) * 1.8 if ys else 3.6
            ax.set_ylim(-0.3, top)
            ax.yaxis.set_major_locator(FixedLocator([t for t in (0, 1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000,
                                                                 5000) if t <= top]))
            ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
            ax.yaxis.set_minor_formatter(NullFormatter())
        elif key == "off":
            ax.margins(y=0.1)  # the longest time off the ground not on the frame
        else:
            ax.set_yscale("log")
            ax.axhline(1.0, color="#7f7f7f", lw=0.8)
            lo, hi = ax.get_ylim()
            ticks = [t for t in (0.05, 0.1, 0.2, 0.3, 0.5, 0.8, 1.0, 1.5, 2.0, 3.0, 5.0, 10.0) if lo <= t <= hi]
            ax.yaxis.set_major_locator(FixedLocator(ticks))
            ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
            ax.yaxis.set_minor_formatter(NullFormatter())
        if key == "wk_rms_body_accel_max":
            span(ax, iso_ad, 0.8, "T1 ≤ 0.8")
            span(ax, iso_de, 1.0, "T4 ≤ 1.0")
        elif key == "body":
            span(ax, small, 0.3, "T5 RMS ≤ 0.3")
            span(ax, event, 1.0, "T6 ≤ 1.0")
        elif key == "dynamic_tyre_load_ratio_max":
            span(ax, iso_ad, 1.0, "T2 ≤ 1.0")
        elif key == "contacts":
            dashes(ax, t3, lambda g: 0.0, "T3 none")
            dashes(ax, iso_de, lambda g: passive[g]["mean"]["bumpstop_contacts_total"], "T4 ≤ passive")
            dashes(ax, t8, lambda g: 0.0, "T8 none")
        elif key == "off":
            dashes(ax, event, lambda g: passive[g]["mean"]["time_tyre_off_s_max"], "T7 ≤ passive")
    for ax in axes:
        start = 0
        for i in range(1, len(order) + 1):
            if i == len(order) or kind[order[i]] != kind[order[start]]:
                if list(_KINDS).index(kind[order[start]]) % 2 == 0:
                    ax.axvspan(start - 0.5, i - 0.5, color="#f2f2f2", zorder=0)
                if ax is axes[0]:
                    ax.annotate({"iso8608": "ISO 8608 class, speed", "bump": "bump height, speed",
                                 "pothole": "pothole", "kerb": "kerb"}[kind[order[start]]],
                                ((start + i - 1) / 2, 1.0), xycoords=("data", "axes fraction"), xytext=(0, 4),
                                textcoords="offset points", ha="center", fontsize=8)
                start = i
    # a thin line where the class (random roads) or the height (bumps, potholes, kerbs) changes
    family = [g.split(" @ ")[0] for g in order]
    for ax in axes:
        for i in range(1, len(order)):
            if family[i] != family[i - 1] and kind[order[i]] == kind[order[i - 1]]:
                ax.axvline(i - 0.5, color="#d0d0d0", lw=0.6, zorder=0)
    names = {g["group"]: _short(g) for g in table}
    axes[-1].set_xticks(range(len(order)), [names[g] for g in order], rotation=90, fontsize=7)
    axes[-1].set_xlim(-0.7, len(order) - 0.3)
    # the verdicts at a glance: one line per controller, in its colour
    lines = []
    for n in others:
        vs = [v for v in a.verdicts if v.controller == n]
        said = {"held": "held", "failed": "FAILED", "not evaluated": "n/a"}
        lines.append((n, "   ".join(f"{v.target} {said.get(v.status, v.status)}" for v in vs)))
    from suspension.analysis.plots import system_label

    head = title or (f"{', '.join(system_label(n, a.controller_objects.get(n)) for n in others) or 'passive'}"
                     f" against passive, inner loop {a.inner}{note}, every condition's road and speed below")
    fig.suptitle(head, fontsize=11, y=0.999)
    top = 0.962 - 0.012 * len(lines)
    for i, (n, text) in enumerate(lines):
        fig.text(0.5, 0.984 - 0.012 * i, f"{n}: {text}", ha="center", va="top", fontsize=8.5, color=colours[n],
                 fontweight="bold")
    handles = [plt.Line2D([], [], ls="", marker="o", color=colours[n], label=n) for n in others]
    handles.append(plt.Line2D([], [], ls="", marker="s", mfc="none", color=colours["passive"],
                              label="passive (travel, contacts, time off the ground)"))
    handles.append(plt.Line2D([], [], ls="--", color=_TARGET_RED, label="target limit (T1–T8, named at its start)"))
    fig.tight_layout(rect=(0, 0, 1, top - 0.012))
    fig.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, top), ncol=len(handles), fontsize=8,
               frameon=False)
    return fig


def _definition() -> dict[str, Any]:
    """The full battery's settings (assess.json records them beside the conditions actually run)."""
    return {"iso8608": {"classes": list(ISO_CLASSES), "speeds_mps": list(ISO_SPEEDS_MPS), "seeds": list(ISO_SEEDS),
                        "duration_s": f"max({ISO_MIN_DURATION_S:g}, ceil({ISO_MIN_LENGTH_M:g} m / speed))",
                        "ramp_in_m": 20.0},
            "bump": {"shape": "1 - cos, both tracks", "heights_m": list(BUMP_HEIGHTS_M), "length_m": BUMP_LENGTH_M,
                     "speeds_mps": list(BUMP_SPEEDS_MPS)},
            "pothole": {"depths_m": list(POTHOLE_DEPTHS_M), "length_m": POTHOLE_LENGTH_M, "side": "right",
                        "speeds_mps": list(EVENT_SPEEDS_MPS)},
            "kerb": {"heights_m": list(KERB_HEIGHTS_M), "side": "both", "stays_up": True,
                     "speeds_mps": list(EVENT_SPEEDS_MPS)},
            "edges": {"ramp_m": EDGE_RAMP_M, "start_m": FEATURE_START_M, "duration_s": EVENT_DURATION_S},
            "quick": {"duration_s": QUICK_DURATION_S, "conditions": [c.label for c in battery(quick=True)]}}


def write_assessment(a: Assessment, out: str | Path, *, provenance: Mapping[str, Any] | None = None,
                     heading: str | None = None, config_file: str | None = None) -> list[str]:
    """Write ``scorecard.csv``, ``scorecard.md``, ``scorecard.png`` and ``assess.json`` to ``out``: all or none.

    ``scorecard.csv``: one row per condition and controller (:attr:`Assessment.rows`: the condition
    columns, ``controller``, every metric, each ratio to passive). ``assess.json``: ``provenance``'s
    entries, the battery (every condition and its road), the targets and their verdicts per controller.

    Parameters
    ----------
    a : Assessment
    out : str or Path
        The output folder (created).
    provenance : mapping, optional
        :func:`suspension.outputs.provenance`'s block.
    heading : str, optional
        A line under scorecard.md's title.
    config_file : str, optional
        The configuration file the car came from, named in scorecard.png's title.

    Returns
    -------
    list of str
        The names of the files written (:data:`OUTPUTS`).

    Raises
    ------
    SimulationError
        A number that is not finite (nothing is written).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> a = assess(Config(), "lqr", "ideal", conditions=[Condition("bump", 10.0, 1.0, height_m=0.03)])
    >>> write_assessment(a, pathlib.Path(tempfile.mkdtemp()) / "as")
    ['scorecard.csv', 'scorecard.md', 'scorecard.png', 'assess.json']
    """
    from suspension.analysis.plots import config_note

    check_type("a", a, Assessment, "an Assessment (what assess returns)")
    check_path("out", out)
    if provenance is not None and not isinstance(provenance, Mapping):
        raise ParameterTypeError(f"provenance = {short_repr(provenance)}: must be a mapping (outputs.provenance)")
    if config_file is not None:
        check_type("config_file", config_file, str)
    data = {**(provenance or {}), "controllers": list(a.controllers), "inner": a.inner, "dt_s": a.dt_s,
            "battery": {"quick": a.quick, "definition": _definition(),
                        "conditions": [c.columns() for c in a.conditions]},
            "metrics": {k: {"unit": u, "what": w} for k, (u, w) in SCORECARD_METRICS.items()},
            "ratio_metrics": list(RATIO_METRICS),
            # every metric column of scorecard.csv (a ratio: <metric>_ratio_to_passive, -)
            "units": {**{k: u for k, (u, _) in SCORECARD_METRICS.items()},
                      **{f"{k}_ratio_to_passive": _unit(f"{k}_ratio_to_passive") for k in RATIO_METRICS}},
            "targets": TARGETS,
            "verdicts": {n: {v.target: v.to_dict() for v in a.verdicts if v.controller == n}
                         for n in a.controllers if n != "passive"}}
    text = to_json(data, what="assess.json")  # a NaN is an error before the folder is made
    for r in a.rows:
        bad = [k for k, v in r.items() if isinstance(v, float) and not math.isfinite(v)]
        if bad:
            raise SimulationError(f"{r['controller']} on {r['condition']}: {bad[0]} = {r[bad[0]]}; not a result")
    columns = [*CONDITION_COLUMNS, "controller", *SCORECARD_METRICS,
               *(f"{k}_ratio_to_passive" for k in RATIO_METRICS)]
    md = scorecard_markdown(a, heading)
    with atomic_dir(out) as tmp:
        write_table(tmp / "scorecard.csv", a.rows, columns=columns)
        (tmp / "scorecard.md").write_text(md, encoding="utf-8")
        plot_scorecard(a, tmp / "scorecard.png", note=config_note(config_file))
        (tmp / "assess.json").write_text(text, encoding="utf-8")
    return list(OUTPUTS)
