"""The H-infinity design specification (:class:`HinfSpec`), its presets and the road energy of eq. (38)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

import numpy as np

from suspension.design.presets import DEFAULT_PRESET, PRESETS  # the names, apart: the CLI reads them at start-up
from suspension.exceptions import ParameterError
from suspension.model.fuzzy import RULES, Membership
from suspension.model.params import ActuatorParams, ArcParams, VehicleParams
from suspension.model.plant import FullCar

# check_number, is_number, short_repr are re-exported: the names design.spec always had
from suspension.validation import check_number, check_type, is_number, short_repr

__all__ = ["HinfSpec", "PRESETS", "DEFAULT_PRESET", "RULE_FORMS", "SYNTHESES", "CLEARANCE_FORMS",
           "BALANCED_MEMBERSHIP", "BALANCED_TYRE_LOAD_RATIO", "BALANCED_CLEARANCE_TRAVEL_RATIO", "BALANCED_KAPPA",
           "preset_spec", "check_rules", "road_energy", "short_repr", "is_number",
           "pole_limit_radps", "FORCE_SCALE_N", "DISTURBANCE_SCALE", "RATTLE_SLACK", "SOLVER_TOL",
           "CASCADE_SEPARATION", "CLEARANCE_STRUT_FACTOR", "CLEARANCE_MEMBERSHIP", "single_rule_spec"]

FORCE_SCALE_N = 1000.0  # the solver sees forces in kN
DISTURBANCE_SCALE = 100.0  # gamma^2/4 is of this order: the solver sees it near 1
RATTLE_SLACK = 1e-3  # (27) is imposed as |deflection| <= sqrt(1 - 1e-3) delta
SOLVER_TOL = 1e-6  # Clarabel's gap and feasibility tolerances; the margin stays well above
#: The outer closed loop's poles are held this many times slower than the inner loop's bandwidth:
#: the usual cascade separation (Moog's valve selection guide asks the same factor of 3 between the
#: valve's 90-degree point and the load resonance it controls), where the command filter's phase
#: lag at the outer loop's fastest pole stays below 28 degrees.
CASCADE_SEPARATION = 3.0
#: The ``clearance`` preset's strut spring and damper, in multiples of the car's passive strut: the
#: largest of 1, 2, 4, 8 for which every vertex closed loop of Table 2's car keeps its poles within
#: 3/4 of the pole region (8 puts the wheel-hop poles at 201-213 rad/s, outside the 184 rad/s region;
#: 4 at 127-138 rad/s). tests/test_clearance.py checks that reason on the design.
CLEARANCE_STRUT_FACTOR = 4.0
#: The ``clearance`` preset's membership breakpoints, as fractions of the rattle limit: the comfort
#: gain alone over the inner 3/8 of the stroke, the clearance gain alone over the outer 1/4.
CLEARANCE_MEMBERSHIP = (0.375, 0.75)


#: How the rules' gains are made. ``per-rule``: each rule minimizes its own bound with the common Q
#: (stage 2, the paper's structure). ``two-gain``: one comfort gain from the single-rule problem for
#: every corner whose premise weights the acceleration, and a clearance gain, the comfort gain plus
#: a strut spring and damper, for every corner near its stop; the blend then certified by one
#: Lyapunov matrix for all 16 vertices. ``whole-car``: rule 1 (every corner in its comfort region)
#: has the comfort gain, every rule with a corner near its stop the clearance gain for the whole
#: car, so the blend is ``h_1 K_comfort + (1 - h_1) K_clearance``; certified by one Lyapunov matrix.
RULE_FORMS = ("per-rule", "two-gain", "whole-car")
#: How the comfort gain is made. ``lmi``: the H-inf LMIs (26)-(28) (stage 1 and 2). ``h2``: the
#: structured H2 synthesis of :mod:`suspension.design.h2` (Wk-weighted ride comfort, the RMS tyre
#: load and travel bounded relative to the passive car); the LMIs then certify it.
SYNTHESES = ("lmi", "h2")
#: How the clearance gain is made: ``strut`` (the comfort gain plus a strut spring and damper) or
#: ``h2`` (the same synthesis as the comfort gain, with ``clearance_travel_ratio`` and
#: ``clearance_tyre_load_ratio`` as its bounds).
CLEARANCE_FORMS = ("strut", "h2")
#: The ``balanced`` preset's membership breakpoints, as fractions of the rattle limit: the comfort
#: gain alone over the inner 3/4 of the stroke, where a random road of classes A-D keeps the
#: suspension (and where the comfort gain is no harsher than the passive car on any bump: the
#: clearance gain costs comfort, so it is only worth its price where a contact is otherwise near).
BALANCED_MEMBERSHIP = (0.75, 1.0)
#: The ``balanced`` comfort rule's bound on RMS dynamic tyre load at every corner, relative to the
#: passive car's on ISO 8608 roads at the design speeds (:data:`suspension.design.h2.DESIGN_SPEEDS_MPS`):
#: the passive car's own, so road holding is never given away for comfort. (0.98 was tried for a
#: margin: the nonlinear simulation through ARC still gave 1.01 x passive on ISO A-D at 20 m/s, at
#: 2-3 % less comfort, so the gap is not the bound's.)
BALANCED_TYRE_LOAD_RATIO = 1.0
#: The ``balanced`` clearance rule's bound on RMS travel, relative to the passive car's on the same
#: roads: 15 % less stroke used than the passive car, at the passive car's road holding. A
#: clearance gain only earns its discomfort where a corner is near its stop; this is the smallest
#: travel of the family whose blend with the comfort gain stayed no harsher in RMS than the passive
#: car on every bump, pothole and kerb of the assessment battery (docs/assumptions.md, "The balanced
#: design").
BALANCED_CLEARANCE_TRAVEL_RATIO = 0.85
#: The ``balanced`` certificate's Lemma-2 weight (N^-2, as ``kappa``): with the gains given, the
#: LMIs (26) are an analysis problem in which kappa only trades the saturation sector's two terms;
#: Table 3's 1.6e-4 leaves Clarabel short of its tolerance on the H2 gains of every car tried,
#: 1.6e-3 solves them all (tests/test_balanced.py).
BALANCED_KAPPA = 1.6e-3


def check_rules(rules: Any, key: str) -> None:
    """Refuse a rule table that PDC cannot blend: rows of four premises, each 0 or 1, and either one
    rule or all 16 combinations once each (only then do the weights sum to 1 at every state).

    Raises
    ------
    ParameterError
        Naming ``key`` (and the entry), the value and what is allowed.

    Parameters
    ----------
    rules : list of lists
        The rule table as written by a user or a file.
    key : str
        The name the messages give it, e.g. ``preset.rules``.

    Returns
    -------
    None

    Examples
    --------
    >>> check_rules([[1, 1, 1, 1]], "rules")
    >>> check_rules([[1, 1]], "rules")
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: rules[0] = [1, 1]: must be a list of 4 premises (FR, FL, RR, RL), each 0 or 1
    """
    if not isinstance(rules, (list, tuple)) or not rules:
        raise ParameterError(f"{key} = {short_repr(rules)}: must be a non-empty list of rules, each a list"
                             " of 4 premises (FR, FL, RR, RL), 0 or 1")
    for j, row in enumerate(rules):
        if not isinstance(row, (list, tuple)) or len(row) != 4:
            raise ParameterError(f"{key}[{j}] = {short_repr(row)}: must be a list of 4 premises (FR, FL, RR,"
                                 " RL), each 0 or 1")
        for i, v in enumerate(row):
            if not is_number(v) or v not in (0, 1):
                raise ParameterError(f"{key}[{j}][{i}] = {short_repr(v)}: must be 0 (weight the deflection)"
                                     " or 1 (weight the acceleration)")
    rows = [tuple(int(v) for v in r) for r in rules]
    if len(rows) != 1 and sorted(rows) != sorted(tuple(int(v) for v in r) for r in RULES):
        raise ParameterError(f"{key}: {len(rows)} rules{' with repeats' if len(set(rows)) < len(rows) else ''};"
                             " must be one rule, or the 16 premise combinations of Table 1 once each"
                             " (otherwise the PDC weights do not sum to 1)")


_FORM_DEFAULTS = {"rule_form": "per-rule", "clearance_stiffness_n_per_m": 0.0, "clearance_damping_ns_per_m": 0.0,
                  "comfort_synthesis": "lmi", "clearance_synthesis": "strut", "tyre_load_ratio": 0.95,
                  "travel_ratio": 1.0, "accel_weight": 1.0, "force_weight": 0.01,
                  "clearance_tyre_load_ratio": 1.0, "clearance_travel_ratio": 0.85}
#: The fields of the H2 synthesis (``comfort_synthesis = "h2"``): a spec that leaves them all at their
#: defaults writes none of them, so the LMI presets' files, keys and shipped designs are those of
#: the version before the H2 synthesis existed.
_SYNTHESIS_FIELDS = ("comfort_synthesis", "clearance_synthesis", "tyre_load_ratio", "travel_ratio", "accel_weight",
                     "force_weight", "clearance_tyre_load_ratio", "clearance_travel_ratio")


def _check_spec_values(v: dict[str, Any], section: str) -> None:
    """Types and ranges of every :class:`HinfSpec` field, named ``<section>.<field>``."""
    if not isinstance(v["name"], str) or not v["name"]:
        raise ParameterError(f"{section}.name = {short_repr(v['name'])}: must be a non-empty string")
    for k in ("epsilon", "kappa", "delta_m", "sigma_n", "road_filter_rad_s", "margin",
              "deflection_weight_per_s2"):
        x = v[k]
        check_number(f"{section}.{k}", x, lo=0.0, whole=True)
    if not v["epsilon"] < 1:
        raise ParameterError(f"{section}.epsilon = {v['epsilon']!r}: must be in (0, 1)")
    for k in ("rho", "road_energy"):
        x = v[k]
        check_number(f"{section}.{k}", x, lo=0.0, whole=True, optional=True)
    if v["rho"] is None and v["road_energy"] is None:
        raise ParameterError(f"{section}.road_energy = None: must be > 0 when rho is taken from the road")
    for k in ("common_lyapunov", "fallback", "impose_pole_region"):
        if not isinstance(v[k], bool):
            raise ParameterError(f"{section}.{k} = {short_repr(v[k])}: must be true or false")
    x = v["max_pole_radps"]
    if x is not None and not (is_number(x) and np.isfinite(x) and x > 0):
        raise ParameterError(f"{section}.max_pole_radps = {short_repr(x)}: must be null (no pole region)"
                             " or a finite number > 0 (rad/s)")
    if v["actuator"] is not None and not isinstance(v["actuator"], ActuatorParams):
        raise ParameterError(f"{section}.actuator = {short_repr(v['actuator'])}: must be null or an ActuatorParams")
    if v["arc"] is not None and not isinstance(v["arc"], ArcParams):
        raise ParameterError(f"{section}.arc = {short_repr(v['arc'])}: must be null or an ArcParams")
    if (v["actuator"] is None) != (v["arc"] is None):
        raise ParameterError(f"{section}.arc = {short_repr(v['arc'])}: must be given together with"
                             f" {section}.actuator (the inner loop the cascade certificate checks), or both null")
    if not isinstance(v["membership"], Membership):
        raise ParameterError(f"{section}.membership = {short_repr(v['membership'])}: must be a Membership")
    check_rules(v["rules"], f"{section}.rules")
    if v["rule_form"] not in RULE_FORMS:
        raise ParameterError(f"{section}.rule_form = {short_repr(v['rule_form'])}: must be one of"
                             f" {', '.join(RULE_FORMS)}")
    for k, unit in (("clearance_stiffness_n_per_m", "N/m"), ("clearance_damping_ns_per_m", "N s/m")):
        check_number(f"{section}.{k}", v[k], lo=0.0, strict=False, unit=unit, whole=True)
    if v["rule_form"] == "two-gain":
        if not v["common_lyapunov"]:
            raise ParameterError(f"{section}.common_lyapunov = false with rule_form = 'two-gain': the two-gain"
                                 " form is certified by one Lyapunov matrix for every rule; must be true")
        if v["rho"] is None:
            raise ParameterError(f"{section}.rho = None with rule_form = 'two-gain': must be a number > 0"
                                 " (the two-gain form takes rho as given)")
    if v["solver"] not in ("CLARABEL", "SCS"):
        raise ParameterError(f"{section}.solver = {short_repr(v['solver'])}: must be CLARABEL or SCS")
    if v["comfort_synthesis"] not in SYNTHESES:
        raise ParameterError(f"{section}.comfort_synthesis = {short_repr(v['comfort_synthesis'])}: must be one of"
                             f" {', '.join(SYNTHESES)}")
    if v["clearance_synthesis"] not in CLEARANCE_FORMS:
        raise ParameterError(f"{section}.clearance_synthesis = {short_repr(v['clearance_synthesis'])}: must be"
                             f" one of {', '.join(CLEARANCE_FORMS)}")
    for k in ("tyre_load_ratio", "travel_ratio", "clearance_tyre_load_ratio", "clearance_travel_ratio"):
        check_number(f"{section}.{k}", v[k], lo=0.0, hi=10.0, whole=True)
    for k in ("accel_weight", "force_weight"):
        check_number(f"{section}.{k}", v[k], lo=0.0, hi=1e6, strict=False, whole=True)
    if v["rule_form"] == "whole-car":
        if not v["common_lyapunov"]:
            raise ParameterError(f"{section}.common_lyapunov = false with rule_form = 'whole-car': the blend is"
                                 " certified by one Lyapunov matrix; must be true")
        if v["rho"] is None:
            raise ParameterError(f"{section}.rho = None with rule_form = 'whole-car': must be a number > 0")
    if v["comfort_synthesis"] == "h2" and v["rule_form"] == "two-gain":
        raise ParameterError(f"{section}.rule_form = 'two-gain' with comfort_synthesis = 'h2': the two-gain form's"
                             " comfort gain is the LMI one; use rule_form = 'whole-car'")


@dataclass(frozen=True)
class HinfSpec:
    """Numbers of one synthesis. See :data:`PRESETS` for what each preset means.

    ``rho`` is the invariant-ellipsoid level; ``None`` means: take it from the design road,
    ``rho = gamma^2/4 * road_energy`` (``road_energy`` = the bound on the integral of |w|^2, m^2/s),
    found by fixed-point iteration on gamma^2 so that eq. (38)-(41) really guarantee the
    deflection and force bounds on any road of that energy.

    Parameters
    ----------
    name : str
        The preset's name (it keys the cache).
    epsilon, kappa : float
        Saturation sector (0, 1) and the weight of Lemma 2.
    rho : float or None
        Ellipsoid level; None takes it from ``road_energy`` by bisection (eq. 38).
    delta_m, sigma_n : float
        Rattle-space bound (m) and force bound (N).
    road_energy : float or None
        The design road's bound on the integral of ``|w|^2`` (m^2/s) that sets ``rho`` when
        ``rho`` is None.
    road_filter_rad_s : float
        ``alpha`` of the design realization's road-shaping filter ``z0' = -alpha z0 + w`` (rad/s,
        :meth:`~suspension.model.plant.FullCar.design`); default ``2 pi x 0.011 cycle/m x 10 m/s``,
        the ISO road's lowest spatial frequency at the paper's speed.
    common_lyapunov : bool
        One ``Q`` for every rule (default: the PDC blend is certified) or one per rule (the paper's
        form, the blend not covered).
    margin : float
        Strictness of the LMIs: each is imposed ``<= -2 margin I`` and certified ``<= -margin I``,
        so it survives the solver's tolerance.
    deflection_weight_per_s2 : float
        With one ``Q`` per rule, the weight (1/s^2) that turns a deflection-weighted rule's
        deflection into its performance row (m/s^2); unused with a common ``Q``.
    membership : Membership
        The premise membership of the rules (on each corner's deflection, m).
    rules : tuple of tuple of int
        The rule premises, one row of four 0/1 per rule (1: the corner weights acceleration);
        default the paper's Table 1 (16 rules).
    solver : str
        The SDP solver, ``"CLARABEL"`` or ``"SCS"``.
    fallback : bool
        Retry with SCS when Clarabel fails (off by default: slow and rarely accurate).

    max_pole_radps : float or None
        The pole region: every rule's closed loop (and so every PDC blend) has all its poles in
        the disk ``|s| < max_pole_radps`` (Chilali & Gahinet 1996), imposed with the common
        Lyapunov matrix. None: no region.
    impose_pole_region : bool
        Impose the region in the LMIs (True), or only certify that the design's poles lie in it
        (False: the ``paper`` preset, whose Table 3 design is reproduced as it is).
    actuator, arc : ActuatorParams and ArcParams, or None
        The inner loop the cascade certificate checks the gains against
        (:func:`~suspension.design.cascade.cascade_check`); both None: no cascade check.
    rule_form : {"per-rule", "two-gain"}
        How the rules' gains are made (:data:`RULE_FORMS`). ``two-gain`` needs a common Q and a
        given ``rho``.
    clearance_stiffness_n_per_m, clearance_damping_ns_per_m : float
        With ``two-gain``: the strut spring (N/m) and damper (N s/m) the clearance gain adds to
        the comfort gain at a corner whose premise weights the deflection (``lambda_i = 0``):
        ``u_i = K_comfort,i x - k d_i - c d_i'``.
    comfort_synthesis : {"lmi", "h2"}
        How the comfort gain is made (:data:`SYNTHESES`).
    clearance_synthesis : {"strut", "h2"}
        How the clearance gain is made (:data:`CLEARANCE_FORMS`).
    tyre_load_ratio, travel_ratio : float
        With ``h2``: the comfort gain's bounds on RMS dynamic tyre load and RMS travel at every
        corner on ISO 8608 roads at 5, 10, 20 and 30 m/s, relative to the passive car's
        (:func:`suspension.design.h2.comfort_gain`).
    accel_weight, force_weight : float
        With ``h2``: the weights of the unweighted corner acceleration and of the force over the
        actuator's limit, beside the Wk-weighted acceleration.
    clearance_tyre_load_ratio, clearance_travel_ratio : float
        With ``clearance_synthesis = "h2"``: the clearance gain's bounds, as the comfort gain's.

    Every value is checked on construction.

    Raises
    ------
    ParameterError
        Naming ``design.<field>``, the value and what is allowed.

    Examples
    --------
    >>> HinfSpec().delta_m, len(HinfSpec().rules)
    (0.012, 16)
    """

    name: str = "paper"
    epsilon: float = 0.96
    kappa: float = 0.00016
    rho: float | None = 1e-4
    delta_m: float = 0.012
    sigma_n: float = 10000.0
    road_energy: float | None = None
    road_filter_rad_s: float = 2 * np.pi * 0.011 * 10.0
    common_lyapunov: bool = True
    margin: float = 1e-5
    deflection_weight_per_s2: float = 100.0
    membership: Membership = field(default_factory=Membership)
    rules: tuple[tuple[int, ...], ...] = tuple(tuple(int(v) for v in r) for r in RULES)
    solver: str = "CLARABEL"
    fallback: bool = False  # retry with SCS when Clarabel fails (off by default: slow, rarely accurate)
    max_pole_radps: float | None = None
    impose_pole_region: bool = True
    actuator: ActuatorParams | None = None
    arc: ArcParams | None = None
    rule_form: str = "per-rule"
    clearance_stiffness_n_per_m: float = 0.0
    clearance_damping_ns_per_m: float = 0.0
    comfort_synthesis: str = "lmi"
    clearance_synthesis: str = "strut"
    tyre_load_ratio: float = 0.95
    travel_ratio: float = 1.0
    accel_weight: float = 1.0
    force_weight: float = 0.01
    clearance_tyre_load_ratio: float = 1.0
    clearance_travel_ratio: float = 0.85

    def __post_init__(self) -> None:
        _check_spec_values({f.name: getattr(self, f.name) for f in fields(self)}, "design")

    @classmethod
    def from_dict(cls, data: Any, section: str = "preset") -> HinfSpec:
        """The spec of a :meth:`to_dict` record, every key required and checked.

        Parameters
        ----------
        data : dict
            A :meth:`to_dict` record (e.g. read from a design file).
        section : str
            The record's name in messages.

        Returns
        -------
        HinfSpec

        Raises
        ------
        ParameterError
            Naming ``<section>.<key>``, the value and what is allowed, for a record that is not an
            object, an unknown or missing key, or a value of the wrong type or range.
        """
        if not isinstance(data, dict):
            raise ParameterError(f"{section} = {short_repr(data)}: must be an object with the keys"
                                 f" {', '.join(f.name for f in fields(cls))}")
        names = [f.name for f in fields(cls)]
        unknown = sorted(set(data) - set(names))
        if unknown:
            raise ParameterError(f"{section}.{unknown[0]}: unknown key; allowed: {', '.join(names)}")
        # files written before the two-gain form existed were all per-rule
        data = {**{k: v for k, v in _FORM_DEFAULTS.items() if k not in data}, **data}
        missing = [k for k in names if k not in data]
        if missing:
            raise ParameterError(f"{section}.{missing[0]}: missing")
        values = dict(data)
        mem = values["membership"]
        if not isinstance(mem, dict):
            raise ParameterError(f"{section}.membership = {short_repr(mem)}: must be an object with the"
                                 " keys low_m, high_m, shape")
        mnames = [f.name for f in fields(Membership)]
        bad = sorted(set(mem) - set(mnames))
        if bad:
            raise ParameterError(f"{section}.membership.{bad[0]}: unknown key; allowed: {', '.join(mnames)}")
        try:
            values["membership"] = Membership(**mem)
        except ParameterError as exc:  # Membership names its fields "membership.<key>"
            raise ParameterError(f"{section}.{exc}") from None
        for key, cls_ in (("actuator", ActuatorParams), ("arc", ArcParams)):
            if values[key] is not None:
                if not isinstance(values[key], dict):
                    raise ParameterError(f"{section}.{key} = {short_repr(values[key])}: must be null or an"
                                         " object of its parameters")
                try:
                    # as recorded (a design made for research keeps its values); the hard limits apply
                    values[key] = cls_.from_dict(values[key], allow_implausible=True)
                except ParameterError as exc:  # the record names its fields "<key>.<field>"
                    raise ParameterError(f"{section}.{exc}") from None
        rules = values["rules"]
        if isinstance(rules, list) and all(isinstance(r, list) for r in rules):
            values["rules"] = tuple(tuple(r) for r in rules)
        _check_spec_values(values, section)
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        """Every field by name, JSON-ready (the inverse of :meth:`from_dict`).

        Returns
        -------
        dict
            The fields; ``membership`` as a dict, ``rules`` as lists; the H2 synthesis' fields only
            when one differs from its default (an LMI spec is written as before they existed).
        """
        d = asdict(self)
        d["rules"] = [list(r) for r in self.rules]
        if all(d[k] == _FORM_DEFAULTS[k] for k in _SYNTHESIS_FIELDS):
            for k in _SYNTHESIS_FIELDS:
                del d[k]
        return d


def road_energy(road_name: str) -> float:
    """Integral of |w|^2 over the four corners for a preset road, w = y0' + alpha y0.

    Parameters
    ----------
    road_name : str
        A preset road (:func:`suspension.model.road.preset`).

    Returns
    -------
    float
        In m^2/s.

    Examples
    --------
    >>> road_energy("mild") > 0
    True
    """
    from suspension.model.road import preset

    r = preset(road_name)
    t = np.arange(0, 6.0, 1e-4)
    d, v = r.corner_inputs(t, 2.6)
    alpha = 2 * np.pi * 0.011 * r.speed_mps
    return float(np.trapezoid(np.sum((v + alpha * d) ** 2, axis=1), t))


def pole_limit_radps(actuator: ActuatorParams, arc: ArcParams) -> float:
    """The pole region the presets set from the actuator: the inner loop's bandwidth with the
    datasheet servo-valve lag, divided by :data:`CASCADE_SEPARATION`.

    Parameters
    ----------
    actuator : ActuatorParams
        Its command filter and ``datasheet_valve_time_constant_s``.
    arc : ArcParams
        Its ``c1``.

    Returns
    -------
    float
        rad/s.

    Examples
    --------
    >>> round(pole_limit_radps(ActuatorParams(), ArcParams()))  # continuous path, a 2.2 ms valve: 87.8 Hz / 3
    184
    >>> round(pole_limit_radps(ActuatorParams(command_path="filtered"), ArcParams()))  # 50 Hz filter: 49.4 Hz / 3
    103
    """
    from suspension.design.cascade import inner_bandwidth_radps

    lag = actuator.datasheet_valve_time_constant_s
    return inner_bandwidth_radps(actuator, arc, lag) / CASCADE_SEPARATION


def preset_spec(name: str, vehicle: VehicleParams | None = None, force_limit_n: float = 13350.0, *,
                actuator: ActuatorParams | None = None, arc: ArcParams | None = None) -> HinfSpec:
    """The design presets (:data:`PRESETS`); ``balanced`` is the default (:data:`DEFAULT_PRESET`).

    ``balanced``: derived from the car and the actuator, not from Table 3. Two gains on the car's 14
    states (none on the road height), each by structured H2 synthesis on ISO 8608 roads at 10, 20
    and 30 m/s (:mod:`suspension.design.h2`): the comfort gain is the most comfortable (Wk-weighted
    body acceleration) whose RMS dynamic tyre load and travel are no worse than the passive car's
    at every corner and speed (``tyre_load_ratio``, ``travel_ratio``); the clearance gain the same
    with its travel held to ``BALANCED_CLEARANCE_TRAVEL_RATIO`` of passive. Rule 1 (every corner
    comfortable) gets the comfort gain, every other rule the clearance gain (``rule_form =
    "whole-car"``), the membership on each corner's travel from ``BALANCED_MEMBERSHIP`` fractions of
    the rattle limit; poles within the inner loop's reach (:func:`pole_limit_radps`) and no slower
    than half the passive car's slowest mode. Certified by one Lyapunov matrix for both gains at
    all 16 vertices of the saturation sector with the rattle bound = the stroke and the force bound
    ``F_max / eps`` (27)-(28), at the largest invariant level that Q allows, the comfort rule's H-inf
    bound on its own, and the ISO-road bounds recomputed independently.

    ``paper``: Table 3 as printed, road velocity (filtered) as the disturbance; each rule's gain
    minimizes its own bound with the common Q (``rule_form = "per-rule"``).

    ``clearance``: the paper's LMIs and numbers for the comfort rule, and rules that differ
    (``rule_form = "two-gain"``): a corner whose premise weights the acceleration gets the comfort
    gain (the single-rule problem of ``paper``), a corner near its stop gets the clearance gain, the
    comfort gain plus a strut spring ``CLEARANCE_STRUT_FACTOR k_s`` and damper
    ``CLEARANCE_STRUT_FACTOR c_s`` (the car's mean passive strut). The membership moves from comfort
    to clearance between ``CLEARANCE_MEMBERSHIP`` fractions of the rattle limit. The blend is
    certified by one Lyapunov matrix for all 16 vertex closed loops.

    ``physical``: rattle bound ``delta`` = the vehicle's rattle limit (m); force bound
    ``sigma = F_max/eps`` with ``F_max`` the actuator force limit (N), so the sector of Lemma 1
    covers the saturation at ``F_max``; ``rho`` from the energy of the ``mild`` road (m^2/s), so the
    bounds are guaranteed on that road; and a pole region ``|s| < max_pole_radps`` from the actuator
    (:func:`pole_limit_radps`: the inner loop's bandwidth / 3), so the hydraulic inner loop can
    follow the outer loop.

    All record ``actuator`` and ``arc``: the inner loop the cascade certificate checks them
    against. ``paper`` and ``clearance`` certify the pole region without imposing it: the comfort
    gain is Table 3's.

    Parameters
    ----------
    name : {"balanced", "clearance", "paper", "physical"}
    vehicle : VehicleParams, optional
        Its rattle limit shapes ``physical`` and ``clearance``, its struts ``clearance``
        (default: the paper's Table 2 car).
    force_limit_n : float
        The actuator force limit (N), for ``physical``.
    actuator : ActuatorParams, optional
        The actuator (default: Table 2's).
    arc : ArcParams, optional
        The inner loop's gains (default: Table 3's).

    Returns
    -------
    HinfSpec

    Raises
    ------
    ParameterError
        An unknown ``preset`` name.

    Examples
    --------
    >>> round(preset_spec("paper").max_pole_radps), preset_spec("paper").impose_pole_region
    (184, False)
    >>> round(preset_spec("physical").max_pole_radps)
    184
    >>> s = preset_spec("clearance")
    >>> s.rule_form, s.clearance_stiffness_n_per_m, s.clearance_damping_ns_per_m, s.membership.low_m
    ('two-gain', 64000.0, 4000.0, 0.03)
    """
    for arg, value, kind in (("vehicle", vehicle, VehicleParams), ("actuator", actuator, ActuatorParams),
                             ("arc", arc, ArcParams)):
        if value is not None:
            check_type(arg, value, kind)
    force_limit_n = check_number("force_limit_n", force_limit_n, lo=0.0, unit="N", whole=True)
    vehicle = vehicle or VehicleParams()
    actuator = actuator or ActuatorParams()
    arc = arc or ArcParams()
    if name in ("paper", "clearance"):
        # the region is certified, not imposed: imposing it moves the solver to other gains of the same
        # gamma (fastest pole 12 Hz instead of 22.8 Hz) and the preset reproduces Table 3 as printed
        spec = HinfSpec(actuator=actuator, arc=arc, max_pole_radps=pole_limit_radps(actuator, arc),
                        impose_pole_region=False)
        if name == "paper":
            return spec
        car = FullCar(vehicle)
        lo, hi = CLEARANCE_MEMBERSHIP
        lim = vehicle.rattle_limit_m
        return replace(spec, name="clearance", rule_form="two-gain",
                       clearance_stiffness_n_per_m=CLEARANCE_STRUT_FACTOR * float(np.mean(car.k_s)),
                       clearance_damping_ns_per_m=CLEARANCE_STRUT_FACTOR * float(np.mean(car.c_s)),
                       membership=Membership(lo * lim, hi * lim))
    if name == "balanced":
        eps = 0.96
        lim = vehicle.rattle_limit_m
        lo, hi = BALANCED_MEMBERSHIP
        # the certificate's LMIs (26)-(28) take the car's stroke and the actuator's force limit; rho is
        # only the level the analysis starts from: synthesize() raises it to the largest the found
        # Lyapunov matrix allows (the road energy the bounds then cover is in the certificate)
        return HinfSpec(name="balanced", epsilon=eps, kappa=BALANCED_KAPPA, rho=1e-6, delta_m=lim,
                        sigma_n=actuator.force_limit_n / eps,
                        membership=Membership(lo * lim, hi * lim), max_pole_radps=pole_limit_radps(actuator, arc),
                        impose_pole_region=False, actuator=actuator, arc=arc, rule_form="whole-car",
                        comfort_synthesis="h2", clearance_synthesis="h2",
                        tyre_load_ratio=BALANCED_TYRE_LOAD_RATIO, travel_ratio=1.0,
                        clearance_tyre_load_ratio=1.0, clearance_travel_ratio=BALANCED_CLEARANCE_TRAVEL_RATIO)
    if name == "physical":
        eps = 0.96
        lim = vehicle.rattle_limit_m
        return HinfSpec(name="physical", epsilon=eps, rho=None, delta_m=lim,
                        sigma_n=force_limit_n / eps, road_energy=road_energy("mild"),
                        membership=Membership(0.25 * lim, 0.75 * lim),
                        max_pole_radps=pole_limit_radps(actuator, arc), actuator=actuator, arc=arc)
    raise ParameterError(f"preset = {name!r}: unknown; allowed: {', '.join(PRESETS)}")


def single_rule_spec(spec: HinfSpec) -> HinfSpec:
    """One rule weighting every corner's acceleration, with every rattle and force bound: the
    constrained H-infinity design in the style of Chen & Guo (2005). Of a two-gain spec
    (``clearance``) it is the comfort rule alone.

    Parameters
    ----------
    spec : HinfSpec

    Returns
    -------
    HinfSpec
        Named ``<name>-single``, with the one rule (1, 1, 1, 1).

    Examples
    --------
    >>> from suspension.design import preset_spec
    >>> single_rule_spec(preset_spec("paper")).rules
    ((1, 1, 1, 1),)
    """
    # the two-gain form's single rule is its comfort rule: the per-rule problem on one rule
    return replace(spec, name=f"{spec.name}-single", rules=((1, 1, 1, 1),), rule_form="per-rule",
                   clearance_stiffness_n_per_m=0.0, clearance_damping_ns_per_m=0.0)
