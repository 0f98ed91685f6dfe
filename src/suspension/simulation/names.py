"""The one table of metric names: every metric of ``metrics.json`` with its unit and what it is.

Every output that carries metrics (``simulate``'s ``metrics.json``, ``compare``'s ``metrics.csv``
and ``metrics.md``, ``sweep``'s ``results.csv``/``.parquet``, ``assess``' ``scorecard.csv``,
``reproduce``'s ``metrics.csv`` and ``report.md``) names them as :func:`metric_table` does and takes
their units from here.

Metrics (:func:`suspension.simulation.metrics.metrics`), ``<C>`` a corner FR, FL, RR, RL:

- ``rms_<signal>[_<C>]`` and ``peak_<signal>[_<C>]`` (RMS over every sample, largest magnitude) of
  every recorded signal (:data:`SIGNAL_DESCRIPTIONS`), in the signal's unit;
- per corner: ``wk_rms_body_accel_<C>``, ``vdv_body_accel_<C>``, ``peak_deflection_ratio_<C>``,
  ``bumpstop_contacts_<C>``, ``dynamic_tyre_load_ratio_<C>``, ``peak_dynamic_tyre_load_ratio_<C>``,
  ``time_tyre_off_s_<C>``, ``actuator_energy_j_<C>``; and ``wk_rms_heave_accel``,
  ``vdv_heave_accel``, ``rattle_limit_m``, ``bumpstop_contacts_total``, ``actuator_energy_j_total``
  (:data:`CORNER_METRICS`, :data:`SCALAR_METRICS`).

A quantity an output derives from them is named by one of the rules of :data:`DERIVED_RULES`,
a suffix on a metric's (or another derived quantity's) name, applied right to left:

- ``<metric>_max``: the largest of ``<metric>_FR``, ``_FL``, ``_RR``, ``_RL`` (the worst corner), in
  the metric's unit;
- ``<metric>_over_rattle_limit``: ``<metric>`` (m) over ``rattle_limit_m``, ``-``;
- ``<metric>_per_s``: ``<metric>`` over the run's duration, the metric's unit per second (J/s: W);
- ``<metric>_ratio_to_passive``: the run's ``<metric>`` over the passive car's on the same road, ``-``;
- ``<metric>_change_from_passive_pct``: ``100 (<metric> - passive) / passive`` on the same road, ``%``;
- ``<metric>_on_<road>``: ``<metric>`` of the run on road preset ``<road>`` (``mild``, ``malevolent``),
  where one row holds several roads (``reproduce``'s ``tradeoff.csv``), in the metric's unit.

So ``rms_deflection_max_over_rattle_limit_ratio_to_passive`` is the worst corner's RMS travel over
the rattle limit, over the passive car's. :func:`unit`, :func:`describe` and :func:`base_metrics`
read any such name.

Examples
--------
>>> unit("rms_body_accel_FR"), unit("vdv_heave_accel"), unit("bumpstop_contacts_total")
('m/s^2', 'm/s^1.75', 'count')
>>> unit("peak_deflection_ratio_max"), unit("actuator_energy_j_total_per_s")
('-', 'W')
>>> base_metrics("rms_deflection_max_over_rattle_limit")
['rms_deflection_FR', 'rms_deflection_FL', 'rms_deflection_RR', 'rms_deflection_RL', 'rattle_limit_m']
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from functools import cache
from typing import NamedTuple

from suspension.exceptions import ParameterError
from suspension.model.params import CORNERS
from suspension.simulation.results import SIGNAL_UNITS
from suspension.validation import check_type

__all__ = ["MetricName", "SIGNAL_DESCRIPTIONS", "CORNER_METRICS", "SCALAR_METRICS", "DERIVED_RULES",
           "metric_table", "metric_names", "inner_metric_names", "unit", "describe", "base_metrics", "units_of",
           "is_metric"]

_CORNER_TEXT = {"FR": "front right", "FL": "front left", "RR": "rear right", "RL": "rear left"}


class MetricName(NamedTuple):
    """A metric's unit and one-line description.

    Parameters
    ----------
    unit : str
        SI unit (``-`` a ratio, ``count`` a count).
    description : str
        What the metric is, in one line.
    """

    unit: str
    description: str


#: What each recorded signal is (its unit: :data:`suspension.simulation.results.SIGNAL_UNITS`).
SIGNAL_DESCRIPTIONS: dict[str, str] = {
    "body_accel": "vertical body acceleration above the corner",
    "deflection": "suspension deflection (travel), positive in compression",
    "deflection_rate": "suspension deflection rate",
    "tyre_deflection": "tyre deflection",
    "road": "road height under the wheel",
    "force": "actual actuator force",
    "force_desired": "desired actuator force (the outer controller's command)",
    "tyre_load": "tyre load (static plus dynamic, >= 0)",
    "bumpstop_force": "bump-stop force",
    "wheel_accel": "vertical wheel acceleration",
    "heave_accel": "body heave acceleration",
    "pitch_accel": "body pitch acceleration",
    "roll_accel": "body roll acceleration",
    "heave": "body heave",
    "pitch": "body pitch angle",
    "roll": "body roll angle",
    "spool": "servo-valve spool position",
    "theta_hat": "ARC's estimate of the actuator's theta",
    "force_filtered": "the command filter's output (the force the inner loop tracks on the sampled path)",
}

#: The per-corner metrics besides RMS and peak: stem -> (unit, description); the name is ``<stem>_<C>``.
CORNER_METRICS: dict[str, MetricName] = {
    "wk_rms_body_accel": MetricName("m/s^2", "ISO 2631-1 Wk-weighted RMS body acceleration"),
    "vdv_body_accel": MetricName("m/s^1.75", "ISO 2631-1 vibration dose value (Wk) of the body acceleration"),
    "peak_deflection_ratio": MetricName("-", "peak |deflection| over the rattle limit"),
    "bumpstop_contacts": MetricName("count", "bump-stop contacts (|deflection| past the rattle limit)"),
    "dynamic_tyre_load_ratio": MetricName("-", "RMS dynamic tyre load over the static load"),
    "peak_dynamic_tyre_load_ratio": MetricName("-", "peak |tyre load - static load| over the static load"),
    "time_tyre_off_s": MetricName("s", "time the tyre is off the ground (zero load)"),
    "actuator_energy_j": MetricName("J", "actuator mechanical work, sum of |F v_rel| dt"),
}

#: The metrics of the whole car: name -> (unit, description).
SCALAR_METRICS: dict[str, MetricName] = {
    "wk_rms_heave_accel": MetricName("m/s^2", "ISO 2631-1 Wk-weighted RMS heave acceleration"),
    "vdv_heave_accel": MetricName("m/s^1.75", "ISO 2631-1 vibration dose value (Wk) of the heave acceleration"),
    "rattle_limit_m": MetricName("m", "the rattle limit (suspension travel to the bump stop)"),
    "bumpstop_contacts_total": MetricName("count", "bump-stop contacts, all corners"),
    "actuator_energy_j_total": MetricName("J", "actuator mechanical work, all four actuators"),
}

#: The rules naming a derived quantity: suffix -> how its value, unit and description follow from
#: the name it is appended to (see the module's docstring).
DERIVED_RULES: dict[str, str] = {
    "_max": "the largest of <name>_FR, _FL, _RR, _RL (the worst corner); <name>'s unit",
    "_over_rattle_limit": "<name> (m) over rattle_limit_m; -",
    "_per_s": "<name> over the run's duration; <name>'s unit per second (J/s: W)",
    "_ratio_to_passive": "<name> over the passive car's <name> on the same road; -",
    "_change_from_passive_pct": "100 (<name> - passive's) / passive's on the same road; %",
    "_on_mild": "<name> of the run on the mild road; <name>'s unit",
    "_on_malevolent": "<name> of the run on the malevolent road; <name>'s unit",
}


def _corner(c: str) -> str:
    return f"{_CORNER_TEXT[c]} corner ({c})"


@cache
def _table() -> dict[str, MetricName]:
    from suspension import core as K  # the recording order, written once there

    out: dict[str, MetricName] = {}
    for name in K.RECORD_ORDER:
        u, what = SIGNAL_UNITS[name], SIGNAL_DESCRIPTIONS[name]
        if name in K.CORNER_SIGNALS:
            for c in CORNERS:
                out[f"rms_{name}_{c}"] = MetricName(u, f"RMS {what}, {_corner(c)}")
                out[f"peak_{name}_{c}"] = MetricName(u, f"peak |{what}|, {_corner(c)}")
        else:
            out[f"rms_{name}"] = MetricName(u, f"RMS {what}")
            out[f"peak_{name}"] = MetricName(u, f"peak |{what}|")
    for c in CORNERS:
        for stem, m in CORNER_METRICS.items():
            out[f"{stem}_{c}"] = MetricName(m.unit, f"{m.description}, {_corner(c)}")
    out.update(SCALAR_METRICS)
    return out


def metric_table() -> dict[str, MetricName]:
    """Every metric a run can have, in ``metrics.json``'s order: name -> (unit, description).

    Returns
    -------
    dict of str to MetricName
        A fresh dict (the metrics of every signal the kernels record: a run records those of its
        inner loop, :func:`inner_metric_names`).

    Examples
    --------
    >>> t = metric_table()
    >>> t["dynamic_tyre_load_ratio_FR"].unit, len(t)
    ('-', 153)
    """
    return dict(_table())


def metric_names(signals: Iterable[str]) -> list[str]:
    """The metric names of a run that recorded ``signals``, in ``metrics.json``'s order.

    Parameters
    ----------
    signals : iterable of str
        Recorded signal names (kernel signals; others have no entry in the table).

    Returns
    -------
    list of str

    Examples
    --------
    >>> metric_names(["body_accel", "heave_accel"])[:3]
    ['rms_body_accel_FR', 'peak_body_accel_FR', 'rms_body_accel_FL']
    """
    have = set(signals)
    out = []
    for name in _table():
        sig = _signal_of(name)
        if sig is None or sig in have:
            out.append(name)
    return out


def inner_metric_names(inner: str | Iterable[str]) -> list[str]:
    """The metrics of a run through inner loop ``inner`` (or the union over several), in table order.

    Parameters
    ----------
    inner : str or iterable of str
        ``"ideal"``, ``"arc"``, ``"backstepping"`` (:data:`suspension.registry.INNER`), or several.

    Returns
    -------
    list of str

    Raises
    ------
    ParameterError
        An unknown inner loop.

    Examples
    --------
    >>> len(inner_metric_names("ideal")), len(inner_metric_names("arc")), len(inner_metric_names(["ideal", "arc"]))
    (129, 153, 153)
    """
    from suspension import core as K

    laws = {"arc": K.LAW_ARC, "backstepping": K.LAW_BACKSTEPPING, "ideal": K.LAW_IDEAL}
    names = [inner] if isinstance(inner, str) else list(inner)
    signals: set[str] = set()
    for n in names:
        if n not in laws:
            raise ParameterError(f"inner = {n!r}: unknown; allowed: {', '.join(laws)}")
        signals.update(K.signal_names(laws[n]))
    return metric_names(signals)


def _signal_of(name: str) -> str | None:
    """The signal a ``rms_``/``peak_`` metric of the table is of; None for the other metrics."""
    for prefix in ("rms_", "peak_"):
        if name.startswith(prefix):
            stem = name[len(prefix):]
            if stem in SIGNAL_UNITS:
                return stem
            for c in CORNERS:
                if stem.endswith(f"_{c}") and stem[:-3] in SIGNAL_UNITS:
                    return stem[:-3]
    return None


def is_metric(name: str) -> bool:
    """Whether ``name`` is a metric of the table (not a derived quantity).

    Parameters
    ----------
    name : str

    Returns
    -------
    bool

    Examples
    --------
    >>> is_metric("rms_force_FR"), is_metric("peak_force_max")
    (True, False)
    """
    return name in _table()


def _resolve(name: str, signal_units: Mapping[str, str]) -> tuple[str, str, list[str]]:
    table = _table()
    if name in table:
        m = table[name]
        return m.unit, m.description, [name]
    for prefix in ("rms_", "peak_"):  # a signal the kernels do not record (a custom inner loop's)
        if name.startswith(prefix):
            stem = name[len(prefix):]
            for sig in (stem, *(stem[:-3] for c in CORNERS if stem.endswith(f"_{c}"))):
                if sig in signal_units:
                    what = "RMS" if prefix == "rms_" else "peak |.|"
                    return str(signal_units[sig]), f"{what} of signal {sig}{stem[len(sig):]}", [name]
    for suffix in DERIVED_RULES:
        if not name.endswith(suffix) or len(name) == len(suffix):
            continue
        base = name[: -len(suffix)]
        if suffix == "_max":
            parts = [_resolve(f"{base}_{c}", signal_units) for c in CORNERS]
            u = parts[0][0]
            what = parts[0][1].rsplit(", front right corner", 1)[0]
            return u, f"{what}, the worst (largest) corner", [b for p in parts for b in p[2]]
        u, what, bases = _resolve(base, signal_units)
        if suffix == "_over_rattle_limit":
            if u != "m":
                raise KeyError(name)
            return "-", f"{what}, over the rattle limit", [*bases, "rattle_limit_m"]
        if suffix == "_per_s":
            return ("W" if u == "J" else f"{u}/s"), f"{what}, per second of the run (mean rate)", bases
        if suffix == "_ratio_to_passive":
            return "-", f"{what}, over the passive car's", bases
        if suffix.startswith("_on_"):
            return u, f"{what}, on the {suffix[4:]} road", bases
        return "%", f"{what}, change from the passive car's (%)", bases
    raise KeyError(name)


def _lookup(name: str, signal_units: Mapping[str, str] | None) -> tuple[str, str, list[str]]:
    check_type("name", name, str)
    try:
        return _resolve(name, signal_units or {})
    except KeyError:
        raise ParameterError(f"metric {name!r}: not a metric of metrics.json nor derived from one by a rule of"
                             f" suspension.simulation.names ({', '.join('<metric>' + s for s in DERIVED_RULES)})"
                             ) from None


def unit(name: str, signal_units: Mapping[str, str] | None = None) -> str:
    """The unit of a metric or derived quantity (``-`` a ratio, ``count`` a count, ``%``).

    Parameters
    ----------
    name : str
        A metric name of :func:`metric_table`, or one derived from one by :data:`DERIVED_RULES`.
    signal_units : mapping, optional
        Units of signals not in the table (a custom inner loop's), for their ``rms_``/``peak_`` metrics.

    Returns
    -------
    str

    Raises
    ------
    ParameterError
        A name that is neither.

    Examples
    --------
    >>> unit("wk_rms_body_accel_max_ratio_to_passive")
    '-'
    """
    return _lookup(name, signal_units)[0]


def describe(name: str, signal_units: Mapping[str, str] | None = None) -> str:
    """The one-line description of a metric or derived quantity (as :func:`unit` reads the name).

    Parameters
    ----------
    name : str
        As for :func:`unit`.
    signal_units : mapping, optional
        As for :func:`unit`.

    Returns
    -------
    str

    Raises
    ------
    ParameterError
        A name that is neither a metric nor derived from one by a rule.

    Examples
    --------
    >>> describe("time_tyre_off_s_max")
    'time the tyre is off the ground (zero load), the worst (largest) corner'
    """
    return _lookup(name, signal_units)[1]


def base_metrics(name: str, signal_units: Mapping[str, str] | None = None) -> list[str]:
    """The metrics of ``metrics.json`` a name is computed from (itself, for a metric).

    Parameters
    ----------
    name : str
        As for :func:`unit`.
    signal_units : mapping, optional
        As for :func:`unit`.

    Returns
    -------
    list of str

    Raises
    ------
    ParameterError
        A name that is neither a metric nor derived from one by a rule.

    Examples
    --------
    >>> base_metrics("peak_force_max")
    ['peak_force_FR', 'peak_force_FL', 'peak_force_RR', 'peak_force_RL']
    """
    return _lookup(name, signal_units)[2]


def units_of(names: Iterable[str], signal_units: Mapping[str, str] | None = None) -> dict[str, str]:
    """``{name: unit}`` of every name (:func:`unit`), in the order given.

    Parameters
    ----------
    names : iterable of str
        Metric names or derived names.
    signal_units : mapping, optional
        As for :func:`unit`.

    Returns
    -------
    dict of str to str

    Raises
    ------
    ParameterError
        A name that is neither a metric nor derived from one by a rule.

    Examples
    --------
    >>> units_of(["rms_force_FR", "bumpstop_contacts_total"])
    {'rms_force_FR': 'N', 'bumpstop_contacts_total': 'count'}
    """
    return {n: unit(n, signal_units) for n in names}
