"""Validated, frozen parameter sets, loaded from and saved to TOML.

Every number a user can set lives in one of the dataclasses here. Validation happens in one
place (:func:`_validate`, called from ``__post_init__``) and is driven by the ``spec`` metadata of
each field, so an out-of-range, non-finite, mistyped or unknown value is refused with one
:class:`ParameterError` that names the field, the value and what is allowed.

Defaults are the paper's Table 2 (vehicle) and Table 3 / Section 4 (actuator, ARC). Values the
paper does not give are chosen here and documented in each field's ``doc``:
rattle limit, bump stops, supply pressure, piston area, spool limit; and the tool's own controller
knobs: the LQR weights (``[lqr]``) and the backstepping gains (``[backstepping]``).

Every number also has a plausible range for a road vehicle and its actuator (:data:`PLAUSIBLE`,
shown by ``suspension config show``): a record refuses a value outside it unless made with the
keyword ``allow_implausible=True`` (not a field: it is kept by :meth:`_Params.replace` and not
compared), which a config's ``[research] allow_implausible = true`` (:class:`ResearchParams`) gives
every table.

``[design]`` holds overrides of the H-infinity design spec (:class:`DesignOverrides`); this layer
keeps them as given, and :mod:`suspension.design.overrides` checks them against the spec's fields
and applies them on top of the preset a command chooses (this layer cannot import the design layer).
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import InitVar, dataclass, field
from pathlib import Path
from typing import Any

from suspension.exceptions import ParameterError, ParameterTypeError
from suspension.validation import check_number, check_path, checked_init, short_repr

__all__ = [
    "ParameterError",
    "VehicleParams",
    "ActuatorParams",
    "ArcParams",
    "LqrParams",
    "BacksteppingParams",
    "ResearchParams",
    "DesignOverrides",
    "Config",
    "load_config",
    "save_config",
    "config_toml",
    "design_overrides_toml",
    "toml_key",
    "toml_value",
    "comment_lines",
    "PLAUSIBLE",
    "plausible_range",
    "RESEARCH_SWITCH",
]

CORNERS = ("FR", "FL", "RR", "RL")


def _p(default: float, unit: str, doc: str, *, lo: float | None = 0.0, strict: bool = True,
       hi: float | None = None, kind: type = float) -> Any:
    """A dataclass field with a validation spec: ``lo < value`` (``<=`` if not strict)."""
    return field(default=default, metadata={"unit": unit, "doc": doc, "lo": lo, "strict": strict,
                                            "hi": hi, "kind": kind})


def _b(default: bool, doc: str) -> Any:
    return field(default=default, metadata={"unit": "", "doc": doc, "kind": bool})


def _c(default: str, choices: tuple[str, ...], doc: str) -> Any:
    """A field that takes one of ``choices``."""
    return field(default=default, metadata={"unit": "", "doc": doc, "kind": str, "choices": choices})


#: How a user allows a value outside its plausible range, in every refusal (docs/assumptions.md).
RESEARCH_SWITCH = ("to use it deliberately (research), set [research] allow_implausible = true in the config or"
                   " study file (Python: allow_implausible=True)")

#: The plausible range of every number of [vehicle], [actuator], [arc], [lqr] and [backstepping]
#: for a road vehicle (passenger car to light truck) and its electrohydraulic actuator:
#: ``"section.field": (lo, hi, why)``, both bounds inclusive. Each is wide, so a real car or light
#: truck is always inside; a value outside is refused (naming the range) unless the record is made
#: with ``allow_implausible=True`` (``[research] allow_implausible = true``). The hard limits of
#: each field (``> 0``, finite, not denormal) apply whatever the switch. ``suspension config show``
#: prints each range beside its field; docs/assumptions.md lists them with these reasons.
PLAUSIBLE: dict[str, tuple[float, float, str]] = {
    "vehicle.sprung_mass_kg": (100.0, 10000.0, "a body: passenger cars 800-3000 kg, light trucks to 5000 kg"),
    "vehicle.pitch_inertia_kgm2": (10.0, 50000.0, "cars 1000-4000 kg m^2, light trucks to 15000 kg m^2"),
    "vehicle.roll_inertia_kgm2": (5.0, 20000.0, "cars 300-1000 kg m^2, light trucks to 5000 kg m^2"),
    "vehicle.a_m": (0.2, 5.0, "CG to an axle: part of a 1.8-4.5 m wheelbase"),
    "vehicle.b_m": (0.2, 5.0, "CG to an axle: part of a 1.8-4.5 m wheelbase"),
    "vehicle.c_m": (0.2, 1.5, "CG to a track: about half of a 1.2-2.1 m track"),
    "vehicle.d_m": (0.2, 1.5, "CG to a track: about half of a 1.2-2.1 m track"),
    "vehicle.spring_front_npm": (1e3, 5e5, "cars 15-40 kN/m at the wheel, light trucks to 300 kN/m"),
    "vehicle.spring_rear_npm": (1e3, 5e5, "cars 15-40 kN/m at the wheel, light trucks to 300 kN/m"),
    "vehicle.damper_front_nspm": (0.0, 5e4, "0 (undamped) to 50 kN s/m; cars 1-5 kN s/m"),
    "vehicle.damper_rear_nspm": (0.0, 5e4, "0 (undamped) to 50 kN s/m; cars 1-5 kN s/m"),
    "vehicle.unsprung_front_kg": (10.0, 300.0, "wheel, tyre, hub and brake: cars 25-60 kg, light trucks to 250 kg"),
    "vehicle.unsprung_rear_kg": (10.0, 300.0, "wheel, tyre, hub and brake: cars 25-60 kg, light trucks to 250 kg"),
    "vehicle.tyre_front_npm": (3e4, 3e6, "tyre vertical stiffness: cars 150-350 kN/m, truck tyres to 1.5 MN/m"),
    "vehicle.tyre_rear_npm": (3e4, 3e6, "tyre vertical stiffness: cars 150-350 kN/m, truck tyres to 1.5 MN/m"),
    "vehicle.rattle_limit_m": (0.01, 0.5, "stroke each way: cars 0.05-0.12 m, off-road vehicles to 0.3 m"),
    "vehicle.bumpstop_stiffness_npm": (1e3, 1e8, "a rubber or PU stop: 10^4-10^6 N/m; a rigid stop 10^8"),
    "vehicle.bumpstop_damping_nspm": (0.0, 1e6, "0 to a very lossy stop"),
    "vehicle.gravity_mps2": (9.7, 9.9, "Earth's surface: 9.78 (equator) to 9.83 m/s^2 (poles)"),
    "actuator.q1_m4": (1e-8, 1e-4, "A^2 of a piston of 1e-4 to 1e-2 m^2 (11-113 mm bore)"),
    "actuator.q2": (1e-9, 1e-3, "a lumped valve coefficient: three decades either side of Table 2's 1.86e-6"),
    "actuator.theta": (1e9, 1e14, "4 beta_e / V_t: bulk modulus 0.2-1.8 GPa over about 0.05-20 L of oil"),
    "actuator.theta_nominal": (1e9, 1e14, "4 beta_e / V_t: bulk modulus 0.2-1.8 GPa over about 0.05-20 L of oil"),
    "actuator.theta_min": (1e9, 1e14, "4 beta_e / V_t: bulk modulus 0.2-1.8 GPa over about 0.05-20 L of oil"),
    "actuator.theta_max": (1e9, 1e14, "4 beta_e / V_t: bulk modulus 0.2-1.8 GPa over about 0.05-20 L of oil"),
    "actuator.kf": (-1000.0, 1000.0, "an equivalent mass (N s^2/m = kg), at most a heavy body's share"),
    "actuator.supply_pressure_pa": (1e6, 5e7, "10-500 bar: mobile hydraulics run 100-350 bar"),
    "actuator.piston_area_m2": (1e-4, 1e-2, "bores of 11-113 mm"),
    "actuator.spool_limit_m": (1e-5, 1e-2, "servo-valve spool strokes: 0.1-2 mm"),
    "actuator.valve_time_constant_s": (0.0, 0.1, "servo and proportional valves: 1-30 ms"),
    "actuator.datasheet_valve_time_constant_s": (1e-4, 0.1, "servo and proportional valves: 1-30 ms"),
    "actuator.command_filter_hz": (1.0, 2000.0, "above the body and wheel modes (1-15 Hz), below the step rate"),
    "actuator.pressure_margin": (0.5, 1.0, "the share of supply pressure the load may use"),
    "arc.c1": (1.0, 1e4, "force-error bandwidth 0.16-1600 Hz: below the 1 kHz step rate"),
    "arc.eta": (0.0, 1e4, "0 (no adaptation) to fast"),
    "arc.epsilon1": (1.0, 1e12, "a force-error bound sqrt(eps1/c1) of 0.1 N to 100 kN at c1 = 100/s"),
    "arc.force_ref_n": (10.0, 1e6, "forces of an actuator: 10 N to 1 MN"),
    "arc.robust_gain_max_per_s": (1.0, 1e5, "below RK4's stability limit at any usable step"),
    "lqr.accel_weight": (0.0, 1e6, "0 (deflection and force only) to six decades above the default"),
    "lqr.deflection_ref_m": (1e-4, 1.0, "0.1 mm to 1 m of deflection"),
    "lqr.force_ref_n": (1.0, 1e6, "1 N to 1 MN of actuator force"),
    "lqr.tyre_load_ref_n": (1.0, 1e7, "1 N to 10 MN of dynamic tyre load (10 MN: the term is negligible)"),
    "backstepping.c1": (0.1, 1000.0, "body motion time constants of 1 ms to 10 s"),
    "backstepping.c2": (0.1, 1000.0, "body motion time constants of 1 ms to 10 s"),
    "backstepping.wheel_damping_factor": (0.0, 20.0, "0 (the paper's law) to 20 passive dampers"),
    # roads (suspension.model.road), by kind: "road.<kind>.<field>"
    **{f"road.{kind}.speed_mps": (0.1, 100.0, "walking pace to 360 km/h")
       for kind in ("bump", "sine", "step", "iso8608", "csv")},
    "road.bump.height_m": (-0.5, 0.5, "a kerb is 0.15 m, a deep pothole 0.2 m; no road wheel follows 0.5 m"),
    "road.bump.length_m": (0.001, 1000.0, "a 1 mm ridge to a 1 km swell"),
    "road.sine.amplitude_m": (-0.5, 0.5, "a kerb is 0.15 m, a deep pothole 0.2 m; no road wheel follows 0.5 m"),
    "road.sine.wavelength_m": (0.001, 10000.0, "a 1 mm texture to a 10 km swell"),
    "road.step.height_m": (-0.5, 0.5, "a kerb is 0.15 m, a deep pothole 0.2 m; no road wheel follows 0.5 m"),
    "road.step.length_m": (0.0, 1e5, "0 (no return) to 100 km"),
    "road.step.ramp_m": (0.0, 100.0, "an edge: sharp (a kerb) to a 100 m ramp"),
    "road.iso8608.length_m": (1.0, 1e7, "1 m to 10000 km of road"),
    "road.iso8608.dx_m": (1e-4, 1.0, "profile grids of 0.1 mm to 1 m (ISO 8608: 0.05-0.25 m)"),
    "road.iso8608.n_min": (1e-4, 10.0, "wavelengths up to 10 km"),
    "road.iso8608.n_max": (0.01, 1000.0, "wavelengths down to 1 mm"),
    "road.iso8608.ramp_m": (0.0, 10000.0, "the fade-in from level: 0 to 10 km (and at most the road's length)"),
}


def plausible_range(name: str) -> tuple[float, float, str] | None:
    """The plausible range ``(lo, hi, why)`` of a ``section.field`` (:data:`PLAUSIBLE`), or None.

    Parameters
    ----------
    name : str
        ``vehicle.sprung_mass_kg``, ``arc.c1``, ...

    Returns
    -------
    tuple or None

    Examples
    --------
    >>> plausible_range("vehicle.gravity_mps2")[:2]
    (9.7, 9.9)
    """
    return PLAUSIBLE.get(name)


def _validate(obj: Any, section: str, allow_implausible: bool = False) -> None:
    for f in dataclasses.fields(obj):
        spec = f.metadata
        value = getattr(obj, f.name)
        name = f"{section}.{f.name}"
        kind = spec.get("kind", float)
        if kind is bool:
            if not isinstance(value, bool):
                raise ParameterError(f"{name} = {value!r}: must be true or false")
            continue
        if kind is str:
            if value not in spec["choices"]:
                raise ParameterError(f"{name} = {value!r}: must be one of {', '.join(spec['choices'])}")
            continue
        x = check_number(name, value, lo=spec.get("lo"), hi=spec.get("hi"), strict=spec.get("strict", True),
                         integer=kind is int, unit=spec["unit"])
        rng = PLAUSIBLE.get(name)
        if rng is not None and not allow_implausible and not rng[0] <= x <= rng[1]:
            raise ParameterError(f"{name} = {value!r}: outside the plausible range {rng[0]:g} to {rng[1]:g}"
                                 f" {spec['unit']} for a road vehicle ({rng[2]}); {RESEARCH_SWITCH}")
        # Store numbers given as ints (or numpy scalars) as floats, so equality and hashing are stable.
        if kind is float and type(value) is not float:
            object.__setattr__(obj, f.name, x)


class _Params:
    """Shared behaviour: validation, dict conversion with unknown-key refusal."""

    _section = ""

    def __post_init__(self, allow_implausible: bool = False) -> None:
        if not isinstance(allow_implausible, bool):
            raise ParameterTypeError(f"allow_implausible = {allow_implausible!r}: must be True or False")
        # kept on the record (not a field: not compared, hashed or written), so replace() keeps it
        object.__setattr__(self, "allow_implausible", allow_implausible)
        _validate(self, self._section, allow_implausible)
        self._check()

    def _check(self) -> None:  # cross-field rules; overridden where needed
        return None

    @classmethod
    def from_dict(cls, data: dict[str, Any], allow_implausible: bool = False) -> Any:
        """The record of a TOML/JSON table; an unknown key is refused, not ignored.

        Parameters
        ----------
        data : dict
            Field values by name.
        allow_implausible : bool
            Accept values outside their plausible range (:data:`PLAUSIBLE`), for research.

        Raises
        ------
        ParameterError
            Not a table, an unknown key, or a bad value (``section.field = value: must be ...``).
        """
        if not isinstance(data, dict):
            raise ParameterTypeError(f"[{cls._section}] must be a table (a dict of its fields), got {short_repr(data)}")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(map(str, data)) - names)
        if unknown:
            raise ParameterError(
                f"{cls._section}.{unknown[0]}: unknown key; allowed keys are {', '.join(sorted(names))}")
        if "allow_implausible" in names:  # the [research] table's own field
            return cls(**data)
        return cls(**data, allow_implausible=allow_implausible)

    def to_dict(self) -> dict[str, Any]:
        """Every field by name (the inverse of :meth:`from_dict`)."""
        return dataclasses.asdict(self)  # type: ignore[call-overload]

    def replace(self, **changes: Any) -> Any:
        """A copy with ``changes``, validated like a new record."""
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]

    @classmethod
    def describe(cls) -> list[tuple[str, Any, str, str]]:
        """(name, default, unit, doc) for every field: used by ``--help`` and the docs."""
        return [(f.name, f.default, f.metadata["unit"], f.metadata["doc"]) for f in dataclasses.fields(cls)]


@checked_init
@dataclass(frozen=True)
class VehicleParams(_Params):
    """The 7-DoF full car. Defaults: the paper's Table 2, front and rear settable apart.

    Geometry follows eq. (1): corner FR at (+a, -c), FL at (+a, +d), RR at (-b, -c), RL at (-b, +d),
    x forward from the centre of gravity, y to the left. Every field is validated on
    construction (units in each field's ``unit``; :meth:`describe` lists them).

    Attributes
    ----------
    sprung_mass_kg : float
        sprung (body) mass m, kg. Default 1300.0.
    pitch_inertia_kgm2 : float
        pitch moment of inertia Iyy, kg*m^2. Default 1842.0.
    roll_inertia_kgm2 : float
        roll moment of inertia Ixx, kg*m^2. Default 550.0.
    a_m : float
        centre of gravity to front axle, m. Default 1.2.
    b_m : float
        centre of gravity to rear axle, m. Default 1.4.
    c_m : float
        centre of gravity to right track (FR, RR), m. Default 0.7.
    d_m : float
        centre of gravity to left track (FL, RL), m. Default 0.8.
    spring_front_npm : float
        front suspension stiffness Kf, N/m. Default 16000.0.
    spring_rear_npm : float
        rear suspension stiffness Kr, N/m. Default 16000.0.
    damper_front_nspm : float
        front suspension damping Bf, N*s/m. Default 1000.0.
    damper_rear_nspm : float
        rear suspension damping Br, N*s/m. Default 1000.0.
    unsprung_front_kg : float
        front unsprung mass, each wheel, kg. Default 60.0.
    unsprung_rear_kg : float
        rear unsprung mass, each wheel, kg. Default 60.0.
    tyre_front_npm : float
        front tyre vertical stiffness kt, N/m. Default 190000.0.
    tyre_rear_npm : float
        rear tyre vertical stiffness kt, N/m. Default 190000.0.
    rattle_limit_m : float
        rattle space: |suspension deflection| at which the bump stop is touched (paper: not given; 80 mm
        is a common passenger-car stroke each way), m. Default 0.08.
    bumpstop_stiffness_npm : float
        bump-stop contact stiffness beyond the rattle limit (paper: not given; 10x the spring), N/m.
        Default 160000.0.
    bumpstop_damping_nspm : float
        bump-stop contact damping while in contact (paper: not given), N*s/m. Default 1000.0.
    gravity_mps2 : float
        gravitational acceleration (sets the static tyre loads), m/s^2. Default 9.81.
    bump_stops : bool
        model the bump stops; false: the suspension is linear at any stroke. Default True.
    tyre_liftoff : bool
        a tyre cannot pull: its load is clipped at zero; false: linear tyre. Default True.

    Raises
    ------
    ParameterError
        A field that is not a finite number within its bounds, e.g. a mass <= 0.

    Examples
    --------
    >>> v = VehicleParams(sprung_mass_kg=1500.0)
    >>> v.sprung_mass_kg, v.a_m, v.b_m
    (1500.0, 1.2, 1.4)
    >>> VehicleParams.from_dict({"sprung_mass_kg": -5})
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: vehicle.sprung_mass_kg = -5: must be > 0 kg
    """

    _section = "vehicle"

    sprung_mass_kg: float = _p(1300.0, "kg", "sprung (body) mass m")
    pitch_inertia_kgm2: float = _p(1842.0, "kg*m^2", "pitch moment of inertia Iyy")
    roll_inertia_kgm2: float = _p(550.0, "kg*m^2", "roll moment of inertia Ixx")
    a_m: float = _p(1.2, "m", "centre of gravity to front axle")
    b_m: float = _p(1.4, "m", "centre of gravity to rear axle")
    c_m: float = _p(0.7, "m", "centre of gravity to right track (FR, RR)")
    d_m: float = _p(0.8, "m", "centre of gravity to left track (FL, RL)")
    spring_front_npm: float = _p(16000.0, "N/m", "front suspension stiffness Kf")
    spring_rear_npm: float = _p(16000.0, "N/m", "rear suspension stiffness Kr")
    damper_front_nspm: float = _p(1000.0, "N*s/m", "front suspension damping Bf", strict=False)
    damper_rear_nspm: float = _p(1000.0, "N*s/m", "rear suspension damping Br", strict=False)
    unsprung_front_kg: float = _p(60.0, "kg", "front unsprung mass, each wheel")
    unsprung_rear_kg: float = _p(60.0, "kg", "rear unsprung mass, each wheel")
    tyre_front_npm: float = _p(190000.0, "N/m", "front tyre vertical stiffness kt")
    tyre_rear_npm: float = _p(190000.0, "N/m", "rear tyre vertical stiffness kt")
    rattle_limit_m: float = _p(
        0.08, "m",
        "rattle space: |suspension deflection| at which the bump stop is touched (paper: not given;"
        " 80 mm is a common passenger-car stroke each way)")
    bumpstop_stiffness_npm: float = _p(
        160000.0, "N/m",
        "bump-stop contact stiffness beyond the rattle limit (paper: not given; 10x the spring)")
    bumpstop_damping_nspm: float = _p(
        1000.0, "N*s/m", "bump-stop contact damping while in contact (paper: not given)", strict=False)
    gravity_mps2: float = _p(9.81, "m/s^2", "gravitational acceleration (sets the static tyre loads)")
    bump_stops: bool = _b(True, "model the bump stops; false: the suspension is linear at any stroke")
    tyre_liftoff: bool = _b(True, "a tyre cannot pull: its load is clipped at zero; false: linear tyre")
    allow_implausible: InitVar[bool] = False  # not a field: accept values outside PLAUSIBLE (research)

    @property
    def linear(self) -> bool:
        """True when both nonlinear effects are off: the simulation is then the linear model."""
        return not (self.bump_stops or self.tyre_liftoff)


@checked_init
@dataclass(frozen=True)
class ActuatorParams(_Params):
    """Electrohydraulic actuator of eq. (42), one per corner (paper Table 2 where given).

    Attributes
    ----------
    q1_m4 : float
        q1 = A^2 of the Merritt model (Table 2), m^4. Default 1.7e-06.
    q2 : float
        q2, valve flow gain times piston area (Table 2), m^5/(s*N^0.5). Default 1.86e-06.
    theta : float
        true theta = 4*beta_e/V_t of the plant (Table 2), N/m^5. Default 3.79e+11.
    theta_nominal : float
        theta the controllers are designed with, N/m^5. Default 3.79e+11.
    theta_min : float
        lower bound theta_m of the adaptation (Table 2), N/m^5. Default 2.25e+11.
    theta_max : float
        upper bound theta_M of the adaptation (Table 2), N/m^5. Default 5.28e+11.
    kf : float
        k_f, acceleration coupling of eq. (42) (Table 2: 0), N*s^2/m. Default 0.0.
    supply_pressure_pa : float
        supply pressure P_s (paper: not given; 1500 psi, the usual value of this literature, caps the
        force near 13.5 kN), Pa. Default 10342500.0.
    piston_area_m2 : float
        piston area A (paper: not given; sqrt(q1) so that q1 = A^2), m^2. Default 0.0013038.
    spool_limit_m : float
        spool travel limit |x_s| (paper: not given), m. Default 0.001.
    valve_time_constant_s : float
        first-order servo-valve lag; 0 = the spool follows its command at once (paper), s. Default 0.0.
    datasheet_valve_time_constant_s : float
        first-order servo-valve lag the cascade certificate checks beside no lag (the simulation uses
        valve_time_constant_s): a Moog D661 Highresponse, 0-100 % step 6.5 ms, tau = 6.5 ms / 3, s.
        Default 0.0022.
    command_path : str
        how the outer loop's force reaches the inner loop: 'continuous' evaluates a state-feedback (PDC,
        H-inf, LQR) outer law at every integration stage and hands ARC its exact derivative; 'filtered'
        holds the sampled force over the step and passes it through the command filter (always so for an
        outer controller written in Python, e.g. backstepping). Default 'continuous'.
    command_filter_hz : float
        natural frequency of the 2nd-order filter that smooths a sampled desired force and gives its
        derivative to the inner loop (command_path = 'filtered'), Hz. Default 50.0.
    pressure_margin : float
        largest |F_a|/(P_s*A) the model allows: load pressure stays below supply. Default 0.99.

    Raises
    ------
    ParameterError
        A field out of its bounds, ``theta_min >= theta_max``, or ``theta_nominal`` outside
        ``[theta_min, theta_max]``.

    Examples
    --------
    >>> a = ActuatorParams()
    >>> a.theta == a.theta_nominal, round(a.force_limit_n)
    (True, 13350)
    """

    _section = "actuator"

    q1_m4: float = _p(1.70e-6, "m^4", "q1 = A^2 of the Merritt model (Table 2)")
    q2: float = _p(1.86e-6, "m^5/(s*N^0.5)", "q2, valve flow gain times piston area (Table 2)")
    theta: float = _p(3.79e11, "N/m^5", "true theta = 4*beta_e/V_t of the plant (Table 2)")
    theta_nominal: float = _p(3.79e11, "N/m^5", "theta the controllers are designed with")
    theta_min: float = _p(2.25e11, "N/m^5", "lower bound theta_m of the adaptation (Table 2)")
    theta_max: float = _p(5.28e11, "N/m^5", "upper bound theta_M of the adaptation (Table 2)")
    kf: float = _p(0.0, "N*s^2/m", "k_f, acceleration coupling of eq. (42) (Table 2: 0)", lo=None)
    supply_pressure_pa: float = _p(
        10.3425e6, "Pa", "supply pressure P_s (paper: not given; 1500 psi, the usual value of this"
        " literature, caps the force near 13.5 kN)")
    piston_area_m2: float = _p(
        1.3038e-3, "m^2", "piston area A (paper: not given; sqrt(q1) so that q1 = A^2)")
    spool_limit_m: float = _p(1.0e-3, "m", "spool travel limit |x_s| (paper: not given)")
    valve_time_constant_s: float = _p(
        0.0, "s", "first-order servo-valve lag; 0 = the spool follows its command at once (paper)",
        strict=False)
    command_path: str = _c(
        "continuous", ("continuous", "filtered"),
        "how the outer loop's force reaches the inner loop: 'continuous' evaluates a state-feedback"
        " (PDC, H-inf, LQR) outer law at every integration stage and hands ARC its exact derivative;"
        " 'filtered' holds the sampled force over the step and passes it through the command filter"
        " (always so for an outer controller written in Python, e.g. backstepping)")
    datasheet_valve_time_constant_s: float = _p(
        2.2e-3, "s", "first-order servo-valve lag the cascade certificate checks beside no lag (it does"
        " not change the simulation: that is valve_time_constant_s). Default: a Moog D661 Highresponse"
        " (ServoJet pilot), 0-100 % step 6.5 ms at 210 bar; tau = 6.5 ms / 3 (a first-order lag reaches"
        " 95 % in 3 tau), a 72 Hz corner (docs/assumptions.md)")
    command_filter_hz: float = _p(
        50.0, "Hz", "natural frequency of the 2nd-order filter that smooths a sampled desired force and"
        " gives its derivative to the inner loop (command_path = 'filtered')")
    pressure_margin: float = _p(
        0.99, "", "largest |F_a|/(P_s*A) the model allows: load pressure stays below supply",
        hi=1.0)
    allow_implausible: InitVar[bool] = False  # not a field: accept values outside PLAUSIBLE (research)

    def _check(self) -> None:
        if self.theta_min >= self.theta_max:
            raise ParameterError(
                f"actuator.theta_min = {self.theta_min:g}: must be < actuator.theta_max = {self.theta_max:g}")
        if not self.theta_min <= self.theta_nominal <= self.theta_max:
            raise ParameterError(
                f"actuator.theta_nominal = {self.theta_nominal:g}: must lie in"
                f" [theta_min, theta_max] = [{self.theta_min:g}, {self.theta_max:g}]")

    @property
    def force_limit_n(self) -> float:
        """Largest force the cylinder can hold, pressure_margin * P_s * A."""
        return self.pressure_margin * self.supply_pressure_pa * self.piston_area_m2


@checked_init
@dataclass(frozen=True)
class ArcParams(_Params):
    """Inner-loop gains of eq. (46) (ARC) and of backstepping force tracking.

    Attributes
    ----------
    c1 : float
        force-error feedback gain c1 (Table 3), 1/s. Default 100.0.
    eta : float
        adaptation rate on the normalized parameter theta/theta_nominal with forces normalized by
        force_ref_n (Table 3's 10; see docs/assumptions.md), 1/s. Default 10.0.
    epsilon1 : float
        robust-term bound epsilon_1 of Lemma 3: V' <= -c1 Z^2 + epsilon_1 (paper: not given; chosen so
        the robust gain stays inside RK4's stability at 1 kHz and the spool does not saturate on the
        malevolent road: |Z| <= sqrt(eps1/c1) = 141 N), N^2/s. Default 2000000.0.
    force_ref_n : float
        force scale of the adaptation normalization (sigma), N. Default 10000.0.
    robust_gain_max_per_s : float
        cap on the robust term's gain on the force error (its worst case, with theta_M): Lemma 3's gain
        grows with the square of F_d' and would exceed RK4's stability at 1 kHz (2.8/dt) in hard
        bump-stop contact; Lemma 3's bound holds while the cap is not active, 1/s. Default 1000.0.

    Raises
    ------
    ParameterError
        A gain that is not a finite number > 0 (``eta`` may be 0: no adaptation).

    Examples
    --------
    >>> ArcParams().replace(c1=50.0).c1
    50.0
    """

    _section = "arc"

    c1: float = _p(100.0, "1/s", "force-error feedback gain c1 (Table 3)")
    eta: float = _p(
        10.0, "1/s", "adaptation rate on the normalized parameter theta/theta_nominal with forces"
        " normalized by force_ref_n (Table 3's 10; see docs/assumptions.md)", strict=False)
    epsilon1: float = _p(
        2.0e6, "N^2/s", "robust-term bound epsilon_1 of Lemma 3: V' <= -c1 Z^2 + epsilon_1"
        " (paper: not given; chosen so the robust gain stays inside RK4's stability at 1 kHz and the"
        " spool does not saturate on the malevolent road: |Z| <= sqrt(eps1/c1) = 141 N)")
    force_ref_n: float = _p(10000.0, "N", "force scale of the adaptation normalization (sigma)")
    robust_gain_max_per_s: float = _p(
        1000.0, "1/s", "cap on the robust term's gain on the force error (its worst case, with theta_M):"
        " Lemma 3's gain grows with the square of F_d' and would exceed RK4's stability at 1 kHz"
        " (2.8/dt) in hard bump-stop contact; Lemma 3's bound holds while the cap is not active")
    allow_implausible: InitVar[bool] = False  # not a field: accept values outside PLAUSIBLE (research)


@checked_init
@dataclass(frozen=True)
class LqrParams(_Params):
    """Cost weights of the ``lqr`` outer controller (:func:`suspension.controllers.statefbk.lqr_gain`).

    The LQR cost is ``integral of sum_i accel_weight * a_i^2 + (d_i / deflection_ref_m)^2 +
    (u_i / force_ref_n)^2 + (l_i / tyre_load_ref_n)^2``, in (m/s^2)^2: ``a_i`` the body acceleration
    over corner i (m/s^2), ``d_i`` its suspension deflection (m), ``u_i`` its actuator force (N),
    ``l_i`` the state part of its dynamic tyre load, ``k_t`` times the wheel's displacement (N; the
    road's part is an input, which a state feedback's cost cannot weigh).

    Why ``tyre_load_ref_n = 950 N``: without a tyre-load term the LQR bought comfort with road
    holding (ISO 8608 class C at 20 m/s, seeds 0-2: 0.76x the passive car's Wk RMS body
    acceleration at 1.41x its RMS dynamic tyre load, worst corner). The goal: the smallest tyre-load
    weight for which its RMS dynamic tyre load on that road is no worse than the passive car's at
    every corner, through the ideal actuator and through ARC (the same to three digits).
    ``scripts/lqr_tyre_weight.py`` measures it: 1000 N gives 1.002x, 975 N 0.994x, 950 N 0.985x; 950 N
    is taken for a margin against seed scatter. The price: Wk RMS acceleration 1.02x passive (the
    comfort the LQR had came from the tyre), RMS deflection 0.75x. Stronger weights first lower
    the tyre load further (0.91x at 700 N) and then raise it again (1.02x at 300 N, with 3x the
    deflection): the state part holds the wheel still against the road's slow undulations.

    Attributes
    ----------
    accel_weight : float
        weight of the squared corner body accelerations (0: deflection and force only), -. Default 1.0.
    deflection_ref_m : float
        the deflection that costs as much as 1 m/s^2 of body acceleration, m. Default 0.01.
    force_ref_n : float
        the actuator force that costs as much as 1 m/s^2 of body acceleration, N. Default 1000.0.
    tyre_load_ref_n : float
        the dynamic tyre load (state part) that costs as much as 1 m/s^2 of body acceleration, N.
        Default 950.0 (above).

    Raises
    ------
    ParameterError
        A weight that is not a finite number, ``accel_weight < 0`` or a reference <= 0.

    Examples
    --------
    >>> LqrParams().force_ref_n
    1000.0
    >>> LqrParams.from_dict({"force_ref_n": 0})
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: lqr.force_ref_n = 0: must be > 0 N
    """

    _section = "lqr"

    accel_weight: float = _p(1.0, "", "weight of the squared corner body accelerations (0: deflection and"
                             " force only)", strict=False)
    deflection_ref_m: float = _p(0.01, "m", "the deflection that costs as much as 1 m/s^2 of body acceleration")
    force_ref_n: float = _p(1000.0, "N", "the actuator force that costs as much as 1 m/s^2 of body acceleration")
    tyre_load_ref_n: float = _p(950.0, "N", "the dynamic tyre load (its state part, k_t times the wheel"
                                " displacement) that costs as much as 1 m/s^2 of body acceleration (1e7: the term"
                                " is negligible, the LQR before it had none)")
    allow_implausible: InitVar[bool] = False  # not a field: accept values outside PLAUSIBLE (research)

    def weights(self) -> dict[str, float]:
        """The weights under the keys :func:`~suspension.controllers.statefbk.lqr_gain` takes.

        Returns
        -------
        dict
            ``accel``, ``deflection_ref_m``, ``force_ref_n``, ``tyre_load_ref_n``.

        Examples
        --------
        >>> LqrParams(accel_weight=2.0).weights()["accel"]
        2.0
        """
        return {"accel": self.accel_weight, "deflection_ref_m": self.deflection_ref_m,
                "force_ref_n": self.force_ref_n, "tyre_load_ref_n": self.tyre_load_ref_n}


@checked_init
@dataclass(frozen=True)
class BacksteppingParams(_Params):
    """Gains of the ``backstepping`` outer controller
    (:class:`~suspension.controllers.backstepping.BacksteppingController`).

    The body's heave, pitch and roll follow ``q'' = -(1 + c1 c2) q - (c1 + c2) q'``. Every field
    is passed to the controller by name (:func:`suspension.registry.make_controller`).

    Attributes
    ----------
    c1 : float
        first backstepping gain: the virtual control alpha = -c1 q, 1/s. Default 10.0.
    c2 : float
        second backstepping gain, on e2 = q' + c1 q, 1/s. Default 10.0.
    wheel_damping_factor : float
        wheel (groundhook) damper c_w = factor x each corner's passive damper coefficient, on the wheel's
        absolute velocity: keeps the wheel hop damped (0: the paper's law without it), -. Default 1.25.

    Raises
    ------
    ParameterError
        A gain that is not a finite number > 0 (``wheel_damping_factor``: >= 0).

    Examples
    --------
    >>> BacksteppingParams(c1=5).c1
    5.0
    """

    _section = "backstepping"

    c1: float = _p(10.0, "1/s", "first backstepping gain: the virtual control alpha = -c1 q")
    c2: float = _p(10.0, "1/s", "second backstepping gain, on e2 = q' + c1 q")
    wheel_damping_factor: float = _p(
        1.25, "", "wheel (groundhook) damper c_w = factor x each corner's passive damper coefficient, on the"
        " wheel's absolute velocity: keeps the wheel hop damped (0: the paper's law without it)", strict=False)
    allow_implausible: InitVar[bool] = False  # not a field: accept values outside PLAUSIBLE (research)


@checked_init
@dataclass(frozen=True)
class ResearchParams(_Params):
    """The ``[research]`` table: switches for deliberate studies outside a road vehicle's range.

    Attributes
    ----------
    allow_implausible : bool
        accept [vehicle], [actuator], [arc], [lqr], [backstepping] values (and road numbers) outside
        their plausible range for a road vehicle (PLAUSIBLE, shown by 'config show'); the hard limits
        (finite, > 0 ...) still apply. Default False.

    Examples
    --------
    >>> ResearchParams().allow_implausible
    False
    """

    _section = "research"

    allow_implausible: bool = _b(
        False, "accept [vehicle], [actuator], [arc], [lqr], [backstepping] values (and road numbers) outside"
        " their plausible range for a road vehicle (each field's 'plausible' range above); the hard limits"
        " (finite, > 0 ...) still apply")

    def __post_init__(self, allow_implausible: bool = False) -> None:  # noqa: ARG002 - its own field
        _validate(self, self._section)


def _freeze(value: Any) -> Any:
    """A TOML value made hashable (arrays as tuples), so a Config compares and hashes."""
    if isinstance(value, (list, tuple)):
        return tuple(_freeze(v) for v in value)
    return value


def _thaw(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_thaw(v) for v in value]
    return value


@checked_init
@dataclass(frozen=True)
class DesignOverrides:
    """The ``[design]`` table: overrides of the H-infinity design spec, as given.

    Each key names a field of :class:`~suspension.design.HinfSpec` (``epsilon``, ``kappa``,
    ``rho``, ``delta_m``, ...); the sub-table ``[design.membership]`` names fields of its
    :class:`~suspension.model.fuzzy.Membership` (``low_m``, ``high_m``, ``shape``). They are applied
    on top of the preset a command chooses (``--preset``, default ``paper``). This record checks
    only the table's shape; :func:`suspension.design.overrides.check_overrides` checks every key
    and value against the spec (the design layer, which this one may not import) and
    :func:`suspension.design.overrides.apply_overrides` applies them.

    Attributes
    ----------
    values : tuple of (str, value)
        The spec fields set, sorted by name.
    membership : tuple of (str, value)
        The membership fields set, sorted by name.

    Raises
    ------
    ParameterError
        ``[design]`` or ``[design.membership]`` not a table, or another sub-table.

    Examples
    --------
    >>> d = DesignOverrides.from_dict({"kappa": 2e-4, "membership": {"high_m": 0.05}})
    >>> d.to_dict()
    {'kappa': 0.0002, 'membership': {'high_m': 0.05}}
    >>> bool(DesignOverrides())
    False
    """

    values: tuple[tuple[str, Any], ...] = ()
    membership: tuple[tuple[str, Any], ...] = ()

    def __bool__(self) -> bool:
        return bool(self.values or self.membership)

    @classmethod
    def from_dict(cls, data: Any) -> DesignOverrides:
        """The overrides of a TOML ``[design]`` table.

        Parameters
        ----------
        data : dict
            Spec fields by name; ``membership`` a table of membership fields.

        Returns
        -------
        DesignOverrides

        Raises
        ------
        ParameterError
            Not a table, ``membership`` not a table, or another sub-table.
        """
        if not isinstance(data, dict):
            raise ParameterError(f"[design] must be a table, got {data!r}")
        mem = data.get("membership", {})
        if not isinstance(mem, dict):
            raise ParameterError(f"design.membership = {mem!r}: must be a table [design.membership] with the"
                                 " keys low_m, high_m, shape")
        for key, value in [*data.items(), *(("membership." + k, v) for k, v in mem.items())]:
            if isinstance(value, dict) and key != "membership":
                raise ParameterError(f"design.{key}: a table; the only sub-table of [design] is"
                                     " [design.membership]")
        values = tuple(sorted((k, _freeze(v)) for k, v in data.items() if k != "membership"))
        return cls(values, tuple(sorted((k, _freeze(v)) for k, v in mem.items())))

    def to_dict(self) -> dict[str, Any]:
        """The table as TOML holds it (the inverse of :meth:`from_dict`).

        Returns
        -------
        dict
            The spec fields set, and ``membership`` when a membership field is set.
        """
        d = {k: _thaw(v) for k, v in self.values}
        if self.membership:
            d["membership"] = {k: _thaw(v) for k, v in self.membership}
        return d


@checked_init
@dataclass(frozen=True)
class Config:
    """All parameter sections of one run.

    Attributes
    ----------
    vehicle : VehicleParams
        The ``[vehicle]`` table; default the paper's Table 2.
    actuator : ActuatorParams
        The ``[actuator]`` table.
    arc : ArcParams
        The ``[arc]`` table (inner-loop gains).
    lqr : LqrParams
        The ``[lqr]`` table (the ``lqr`` controller's cost weights).
    backstepping : BacksteppingParams
        The ``[backstepping]`` table (the ``backstepping`` controller's gains).
    design : DesignOverrides
        The ``[design]`` table: overrides of the design spec of the preset a command chooses.
    research : ResearchParams
        The ``[research]`` table: ``allow_implausible = true`` lets values outside their plausible
        range (:data:`PLAUSIBLE`) through, for a deliberate study.

    Raises
    ------
    ParameterTypeError
        A section that is not its record (``Config(vehicle="car")``).

    Examples
    --------
    >>> cfg = Config.from_dict({"vehicle": {"sprung_mass_kg": 1400.0}})
    >>> cfg.vehicle.sprung_mass_kg, cfg.arc == ArcParams()
    (1400.0, True)
    >>> Config.from_dict({"vehicle": {"sprung_mass_kg": 1e5}})
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: vehicle.sprung_mass_kg = 100000.0: outside the plausible range 100 to ...
    >>> research = {"vehicle": {"sprung_mass_kg": 1e5}, "research": {"allow_implausible": True}}
    >>> Config.from_dict(research).vehicle.sprung_mass_kg
    100000.0
    """

    vehicle: VehicleParams = field(default_factory=VehicleParams)
    actuator: ActuatorParams = field(default_factory=ActuatorParams)
    arc: ArcParams = field(default_factory=ArcParams)
    lqr: LqrParams = field(default_factory=LqrParams)
    backstepping: BacksteppingParams = field(default_factory=BacksteppingParams)
    design: DesignOverrides = field(default_factory=DesignOverrides)
    research: ResearchParams = field(default_factory=ResearchParams)

    def __post_init__(self) -> None:
        for name, record in SECTIONS.items():
            value = getattr(self, name)
            if not isinstance(value, record):
                raise ParameterTypeError(f"Config.{name} = {short_repr(value)}: must be a"
                                         f" {record.__module__}.{record.__name__} (the [{name}] table)")

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Config:
        """The config of a dict of tables (each optional), as :func:`read_toml` returns them.

        Parameters
        ----------
        data : dict
            Tables by section name: ``vehicle``, ``actuator``, ``arc``, ``lqr``, ``backstepping``,
            ``design``, ``research``; a missing one keeps its defaults. ``research.allow_implausible``
            applies to every other table.

        Returns
        -------
        Config

        Raises
        ------
        ParameterError
            Not a dict, an unknown section, or any refusal of the sections' own :meth:`from_dict`.
        """
        if not isinstance(data, dict):
            raise ParameterTypeError(f"config = {short_repr(data)}: must be a dict of tables ({', '.join(SECTIONS)})")
        unknown = sorted(set(map(str, data)) - set(SECTIONS))
        if unknown:
            raise ParameterError(f"[{unknown[0]}]: unknown section; allowed: {', '.join(SECTIONS)}")
        research = ResearchParams.from_dict(data.get("research", {}))
        tables: dict[str, Any] = {"research": research}
        for k, v in data.items():
            if k == "research":
                continue
            record = SECTIONS[k]
            tables[k] = record.from_dict(v) if record is DesignOverrides else \
                record.from_dict(v, allow_implausible=research.allow_implausible)
        return cls(**tables)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Every section as a dict (the inverse of :meth:`from_dict`).

        Returns
        -------
        dict of str to dict
            ``design`` holds only the overrides set.
        """
        return {name: getattr(self, name).to_dict() for name in SECTIONS}


#: The sections of a config file, in the order they are written, and their records.
SECTIONS: dict[str, Any] = {"vehicle": VehicleParams, "actuator": ActuatorParams, "arc": ArcParams,
                            "lqr": LqrParams, "backstepping": BacksteppingParams, "research": ResearchParams,
                            "design": DesignOverrides}


def read_toml(path: str | Path, what: str) -> dict[str, Any]:
    """A TOML file as a dict, or one ParameterError naming ``what`` file and why.

    Parameters
    ----------
    path : str or Path
        The file.
    what : str
        What the file is, for the message (``config``, ``study``).

    Returns
    -------
    dict

    Raises
    ------
    ParameterError
        The file cannot be read, is not UTF-8 or is not valid TOML.

    Examples
    --------
    >>> read_toml("/nonexistent.toml", "config")
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: config file '/nonexistent.toml': cannot be read (No such file or directory)
    """
    from suspension.inputs import read_input

    path = Path(check_path("path", path))
    raw = read_input(path, what)  # a regular file of bounded size: never /dev/zero, never a FIFO
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:  # TOML is UTF-8 by definition
        line = raw[:exc.start].count(b"\n") + 1
        raise ParameterError(f"{what} file {str(path)!r}: not UTF-8 text (byte 0x{raw[exc.start]:02x} on line"
                             f" {line}); save it as UTF-8") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{what} file {str(path)!r}: not valid TOML ({exc})") from None
    except ValueError as exc:  # an integer of more than 4300 digits: Python's int-from-text limit
        raise ParameterError(f"{what} file {str(path)!r}: holds a number beyond any float ({exc})"
                             .replace("; use sys.set_int_max_str_digits() to increase the limit", "")) from None


def load_config(path: str | Path) -> Config:
    """Read a TOML file with optional ``[vehicle]``, ``[actuator]``, ``[arc]``, ``[lqr]``,
    ``[backstepping]`` and ``[design]`` tables.

    ``[design]``'s keys are checked against the design spec by
    :func:`suspension.design.overrides.check_overrides` (the CLI calls it right after this).

    Parameters
    ----------
    path : str or Path
        The TOML file; missing tables and keys keep the paper's defaults.

    Returns
    -------
    Config

    Raises
    ------
    ParameterError
        See :func:`read_toml` and :meth:`Config.from_dict`; the message names the file.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "car.toml"
    >>> _ = p.write_text("[vehicle]\\nsprung_mass_kg = 1450.0\\n")
    >>> load_config(p).vehicle.sprung_mass_kg
    1450.0
    """
    data = read_toml(path, "config")
    try:
        return Config.from_dict(data)
    except ParameterError as exc:
        raise ParameterError(f"config file {str(path)!r}: {exc}") from None


_BARE_KEY = frozenset("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_-")


def toml_key(key: str) -> str:
    """``key`` as a TOML key: bare when it can be, else a quoted string.

    Parameters
    ----------
    key : str

    Returns
    -------
    str

    Raises
    ------
    ParameterTypeError
        ``key`` is not a str.

    Examples
    --------
    >>> toml_key("c1"), toml_key("a b")
    ('c1', '"a b"')
    """
    import json

    if not isinstance(key, str):
        raise ParameterTypeError(f"key = {short_repr(key)}: must be a str")
    return key if key and set(key) <= _BARE_KEY else json.dumps(key)


def toml_value(value: Any) -> str:
    """One value as TOML (``None``, which TOML lacks, as the string ``"none"``).

    Parameters
    ----------
    value : bool, int, float, str, None, or a list/tuple of them

    Returns
    -------
    str
        A float keeps every digit (``repr``), so it reads back equal.

    Raises
    ------
    ParameterError
        A value of another type.

    Examples
    --------
    >>> toml_value(True), toml_value(1e-5), toml_value("cosine"), toml_value(None), toml_value((1, 0))
    ('true', '1e-05', '"cosine"', '"none"', '[1, 0]')
    """
    import json

    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)  # 'inf' and 'nan' are TOML too
    if isinstance(value, str):
        return json.dumps(value)  # a basic string; JSON's escapes are TOML's
    if value is None:
        return '"none"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    raise ParameterError(f"value {value!r}: has no TOML form (a number, true/false, a string or a list)")


def comment_lines(text: str, width: int = 100) -> list[str]:
    """``text`` as TOML comment lines of at most ``width`` characters.

    Parameters
    ----------
    text : str
    width : int

    Returns
    -------
    list of str
        Each line starts with ``# ``; none for an empty text.

    Examples
    --------
    >>> comment_lines("sprung mass")
    ['# sprung mass']
    """
    import textwrap

    return textwrap.wrap(text, width=width, initial_indent="# ", subsequent_indent="# ") if text else []


def _title(record: type) -> str:
    """The first paragraph of a record's docstring, without reST markup."""
    import re

    para = " ".join((record.__doc__ or "").strip().split("\n\n")[0].split())
    para = re.sub(r":\w+:`~?([^`<]*?)\s*(?:<[^>]*>)?`", r"\1", para)
    return para.replace("``", "")


def _field_comment(unit: str, default: Any, plausible: tuple[float, float, str] | None = None) -> str:
    rng = f"; plausible {plausible[0]:g} to {plausible[1]:g}" if plausible else ""
    return f"{unit + '; ' if unit else ''}default {toml_value(default)}{rng}"


def config_toml(config: Config, design_section: str | None = None) -> str:
    """``config`` as commented TOML: every table and field, its value, unit, default and meaning.

    :func:`load_config` reads the text back to an equal Config.

    Parameters
    ----------
    config : Config
    design_section : str, optional
        The text of the ``[design]`` table to write (e.g. with the preset's values as comments,
        :func:`suspension.design.overrides.design_toml`); default: the overrides set, bare.

    Returns
    -------
    str

    Raises
    ------
    ParameterTypeError
        ``config`` is not a Config.

    Examples
    --------
    >>> text = config_toml(Config())
    >>> "sprung_mass_kg = 1300.0  # kg; default 1300.0" in text
    True
    >>> Config.from_dict(tomllib.loads(text)) == Config()
    True
    """
    if not isinstance(config, Config):
        raise ParameterTypeError(f"config = {short_repr(config)}: must be a Config")
    lines: list[str] = []
    for name, record in SECTIONS.items():
        if name == "design":
            continue
        lines += comment_lines(_title(record))
        lines.append(f"[{name}]")
        for fname, default, unit, doc in record.describe():
            lines += comment_lines(doc)
            lines.append(f"{toml_key(fname)} = {toml_value(getattr(getattr(config, name), fname))}"
                         f"  # {_field_comment(unit, default, PLAUSIBLE.get(f'{name}.{fname}'))}")
        lines.append("")
    if design_section is None:
        design_section = design_overrides_toml(config.design)
    return "\n".join(lines) + "\n" + design_section.rstrip("\n") + "\n"


def design_overrides_toml(overrides: DesignOverrides) -> str:
    """The ``[design]`` table of ``overrides``, bare (no comments).

    Parameters
    ----------
    overrides : DesignOverrides

    Returns
    -------
    str
        ``[design]`` with the spec fields set, then ``[design.membership]`` when one is set.

    Examples
    --------
    >>> print(design_overrides_toml(DesignOverrides.from_dict({"kappa": 2e-4})))
    [design]
    kappa = 0.0002
    <BLANKLINE>
    """
    d = overrides.to_dict()
    mem = d.pop("membership", {})
    lines = ["[design]", *(f"{toml_key(k)} = {toml_value(v)}" for k, v in d.items()), ""]
    if mem:
        lines += ["[design.membership]", *(f"{toml_key(k)} = {toml_value(v)}" for k, v in mem.items()), ""]
    return "\n".join(lines)


def save_config(config: Config, path: str | Path) -> None:
    """Write ``config`` as TOML that :func:`load_config` reads back to an equal Config.

    Parameters
    ----------
    config : Config
        What to write (every field, defaults included, with units as comments: :func:`config_toml`).
    path : str or Path
        The TOML file, written atomically.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "all.toml"
    >>> save_config(Config(), p)
    >>> load_config(p) == Config()
    True
    """
    from suspension.outputs import atomic_write_text

    check_path("path", path)
    atomic_write_text(path, config_toml(config))
