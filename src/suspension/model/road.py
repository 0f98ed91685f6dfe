"""Road profiles and the per-corner road inputs they make.

A road is a pair of track profiles (left, right) over distance ``x`` (m) travelled at a constant
``speed_mps``. At ``t = 0`` the front axle is at ``x = 0`` and the rear axle at ``x = -(a+b)``, so
the rear wheels see the front ones' road ``(a+b)/V`` later, and a run of ``duration_s`` puts the
wheels on ``x`` in ``[-(a+b), speed_mps * duration_s]``. Corners FR and RR run on the right track,
FL and RL on the left.

Kinds: :class:`BumpRoad` (1 - cos), the presets ``mild`` and ``malevolent`` (:func:`preset`),
:class:`ISO8608Road` (random, seeded, as long as the run needs), :class:`SineRoad`,
:class:`StepRoad` (step or pothole with smoothed edges), and :class:`ProfileRoad` (a user CSV
``x_m,left_m,right_m``). :func:`parse_road` turns a command-line spec into a road.

Every road answers :meth:`Road.check_run`: it refuses (:class:`ParameterError`) a run it cannot
cover truthfully, before any work: a profile that ends before the run does, or a feature too short
for the run's road step ``speed_mps * dt_s`` (see :data:`MIN_STEPS`). :meth:`Road.describe` says
how the road was made, in JSON-ready plain values.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import hashlib
import io
import math
from abc import ABC, abstractmethod
from dataclasses import InitVar, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from suspension.exceptions import ParameterError
from suspension.model.params import PLAUSIBLE, RESEARCH_SWITCH
from suspension.validation import (
    DECIMAL_TEXT,
    NUMBER_RULE,
    check_array,
    check_number,
    check_path,
    check_whole_steps,
    checked_init,
    parse_number,
)

__all__ = ["Road", "BumpRoad", "SineRoad", "StepRoad", "ISO8608Road", "ProfileRoad", "preset",
           "parse_road", "PRESETS", "ISO_CLASSES", "SPEC_KEYS", "MIN_STEPS", "ISO_MARGIN_M",
           "CSV_STEP_TOLERANCE_M"]

SIDES = ("both", "left", "right")
N0 = 0.1  # ISO 8608 reference spatial frequency, cycle/m
# ISO 8608 geometric-mean displacement PSD at n0 = 0.1 cycle/m, m^3, classes A..H.
ISO_CLASSES = {k: 16e-6 * 4.0 ** i for i, k in enumerate("ABCDEFGH")}
# The paper gives only the heights (0.03 m, 0.12 m); length, speed and start are our choice.
PRESETS = {
    "mild": dict(height_m=0.03, length_m=5.0, speed_mps=10.0, start_m=1.0),
    "malevolent": dict(height_m=0.12, length_m=5.0, speed_mps=10.0, start_m=1.0),
}
# A bump, step edge, pothole or sine wavelength must span at least this many RK4 steps of the
# road (speed * dt): 5 steps are 10 road samples, as RK4 also samples at every half step.
MIN_STEPS = 5
# A profile road may differ from its own average over one road step (speed x dt) by at most this
# much: anything larger is a feature shorter than the step, which the run would skip or alias. 2 mm
# passes a 5 cm long, 5 cm high 1 - cos bump at 10 m/s and 1 ms (1.6 mm) and measured roads sampled
# every millimetre, and refuses a cliff (0.15 m for a 0.3 m rise over 1 mm).
CSV_STEP_TOLERANCE_M = 0.002
# An ISO road sized to a run (parse_road with duration_s) is this much longer than the front
# axle travels, so the engines' look-ahead sample past the end is still on the road.
ISO_MARGIN_M = 10.0
# The keys each ``kind:key=value,...`` spec takes, the required ones first (see parse_road).
SPEC_KEYS = {
    "bump": ("height_m", "length_m", "start_m", "side", "speed_mps"),
    "sine": ("amplitude_m", "wavelength_m", "side", "speed_mps"),
    "step": ("height_m", "start_m", "length_m", "ramp_m", "side", "speed_mps"),
    "iso8608": ("length_m", "dx_m", "ramp_m", "n_min", "n_max", "speed_mps"),
}
_REQUIRED = {"bump": ("height_m",), "sine": ("amplitude_m",), "step": ("height_m",), "iso8608": ()}
_TOL = 1e-9  # relative slack in coverage and resolution comparisons (floating point only)


def _side(value: str) -> str:
    if not isinstance(value, str) or value not in SIDES:
        raise ParameterError(f"road.side = {value!r}: must be one of {', '.join(SIDES)}")
    return value


def _seconds(name: str, value: float) -> float:
    # the one validator, as the engines' own check: a bad --duration / --dt reads the same wherever caught
    return check_number(name, value, lo=0.0, unit="s", whole=True)


def _plausible(road: Any, kind: str, allow: Any) -> None:
    """Refuse a field of ``road`` outside its plausible range (``PLAUSIBLE["road.<kind>.<field>"]``)
    unless ``allow`` (the road's ``allow_implausible``); keep the switch on the road."""
    if not isinstance(allow, bool):
        raise ParameterError(f"allow_implausible = {allow!r}: must be True or False")
    object.__setattr__(road, "allow_implausible", allow)
    if allow:
        return
    prefix = f"road.{kind}."
    for key, (lo, hi, why) in PLAUSIBLE.items():
        if key.startswith(prefix):
            name = key[len(prefix):]
            value = getattr(road, name)
            if value is not None and not lo <= value <= hi:
                unit = "cycle/m" if name.startswith("n_") else "m/s" if name.endswith("_mps") else "m"
                article = "an" if kind[0] in "aeiou" else "a"
                raise ParameterError(f"road.{name} = {value!r}: outside the plausible range {lo:g} to {hi:g} {unit}"
                                     f" for {article} {kind} road ({why}); {RESEARCH_SWITCH}")


def _down(value: float) -> str:
    """``value`` rounded DOWN to 3 significant digits: a limit quoted to the user must be safe to use."""
    if value <= 0 or not math.isfinite(value):
        return f"{value:g}"
    q = 10.0 ** (math.floor(math.log10(value)) - 2)
    return f"{math.floor(value / q * (1 + 1e-12)) * q:g}"


def _plain(value: Any) -> Any:
    """``value`` as a JSON-ready plain value, or ``None`` if it has none (arrays, objects)."""
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, np.generic) and np.ndim(value) == 0:
        return _plain(value.item())
    if isinstance(value, (list, tuple)):
        items = [_plain(v) for v in value]
        return items if all(v is not None or o is None for v, o in zip(items, value, strict=True)) else None
    return None


def _resolved(what: str, length: float, speed: float, dt: float, steps: float) -> None:
    """Refuse a feature ``length`` m long that spans fewer than ``steps`` road steps ``speed * dt``."""
    step = speed * dt
    if length < steps * step * (1 - _TOL):
        raise ParameterError(
            f"{what} = {length:g} m spans fewer than {steps:g} steps of speed x dt = {speed:g} m/s x"
            f" {dt:g} s = {step:g} m, so the run cannot resolve it; use dt <= {_down(length / (steps * speed))} s"
            f" or speed_mps <= {_down(length / (steps * dt))} m/s, or {what} >= {steps * step:.3g} m")


class Road(ABC):
    """Base class: two track profiles over distance, driven at ``speed_mps``.

    Subclasses implement :meth:`profile` and :meth:`slope`; see docs/architecture.md, "How to
    add a road".

    Examples
    --------
    >>> disp, vel = BumpRoad(0.05, start_m=0.0).corner_inputs([0.25], wheelbase_m=2.6)
    >>> disp.shape, round(float(disp[0, 0]), 4)  # FR at the crest (x = 2.5 m of 5)
    ((1, 4), 0.05)
    """

    speed_mps: float

    @abstractmethod
    def profile(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Left and right track heights (m) at distances ``x`` (m).

        Parameters
        ----------
        x : array_like
            Distances along the road (m), from the front axle's position at t = 0.

        Returns
        -------
        left, right : ndarray
            The heights (m), shaped like ``x``.
        """

    @abstractmethod
    def slope(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """d(height)/dx of the left and right tracks at ``x``.

        Parameters
        ----------
        x : array_like
            Distances along the road (m).

        Returns
        -------
        left, right : ndarray
            The slopes (m/m), shaped like ``x``; times ``speed_mps`` the road's vertical velocity.
        """

    def corner_inputs(self, t: np.ndarray, wheelbase_m: float) -> tuple[np.ndarray, np.ndarray]:
        """Road displacement (m) and velocity (m/s) under each corner: two arrays ``(len(t), 4)``.

        The front wheels are at ``x = speed_mps t``, the rear ones ``wheelbase_m`` behind; corners
        in the order FR, FL, RR, RL (right wheels on the right track).

        Parameters
        ----------
        t : array_like
            Times (s).
        wheelbase_m : float
            Front to rear axle, ``a + b`` (m).

        Returns
        -------
        disp, vel : ndarray
            ``(len(t), 4)`` road height (m) and its rate (m/s) under each corner.
        """
        t = check_array("t", t, finite=False)
        wheelbase_m = check_number("wheelbase_m", wheelbase_m, lo=0.0, strict=False, unit="m", whole=True)
        xf = self.speed_mps * t
        xr = xf - wheelbase_m
        lf, rf = self.profile(xf)
        lr, rr = self.profile(xr)
        slf, srf = self.slope(xf)
        slr, srr = self.slope(xr)
        disp = np.stack([rf, lf, rr, lr], axis=-1)
        vel = self.speed_mps * np.stack([srf, slf, srr, slr], axis=-1)
        return disp, vel

    def describe(self) -> dict[str, Any]:
        """How the road was made, as JSON-ready plain values (str, float, int, bool, None, lists).

        Returns
        -------
        dict
            ``kind`` (the class name) and the road's public settings. Values with no plain form
            (arrays, objects) are left out; the road kinds here override this to say what they hold.
        """
        if dataclasses.is_dataclass(self):
            items = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.init}
        else:
            items = dict(vars(self))
        out: dict[str, Any] = {"kind": type(self).__name__}
        for k, v in items.items():
            if k.startswith("_"):
                continue
            p = _plain(v)
            if p is not None or v is None:
                out[k] = p
        return out

    def check_run(self, duration_s: float, dt_s: float, wheelbase_m: float) -> None:
        """Refuse a run this road cannot cover truthfully, before any work.

        Parameters
        ----------
        duration_s, dt_s : float
            Simulated time and RK4 step (s); the wheels travel ``x`` in
            ``[-wheelbase_m, speed_mps * duration_s]`` and the road is sampled every
            ``speed_mps * dt_s / 2`` m.
        wheelbase_m : float
            Front to rear axle, ``a + b`` (m).

        Raises
        ------
        ParameterError
            A bad argument, or (in the road kinds that override this) a road that ends before the
            run does or a feature shorter than :data:`MIN_STEPS` road steps. The base class checks
            only the arguments: a road defined by a formula everywhere covers any run.
        """
        _seconds("duration", duration_s)
        _seconds("dt", dt_s)
        check_whole_steps(duration_s, dt_s)  # the run ends at duration_s: the road must cover that, no more
        check_number("wheelbase_m", wheelbase_m, lo=0.0, strict=False, unit="m", whole=True)


def _by_side(side: str, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    zero = np.zeros_like(h)
    return (h if side in ("both", "left") else zero, h if side in ("both", "right") else zero)


@checked_init
@dataclass
class BumpRoad(Road):
    """A 1 - cos bump ``h/2 (1 - cos(2 pi (x - start)/length))`` on ``start <= x <= start+length``.

    Attributes
    ----------
    height_m : float
        Crest height ``h`` (m); negative for a dip.
    length_m : float
        Length along the road (m), > 0.
    speed_mps : float
        Forward speed (m/s), > 0.
    start_m : float
        Where the front axle meets the bump (m from its position at t = 0).
    side : str
        ``"both"``, ``"left"`` or ``"right"``: the track(s) carrying the feature; the other is flat.

    Raises
    ------
    ParameterError
        A height or start that is not a finite number, a length or speed not > 0, a bad side.

    Examples
    --------
    >>> left, right = BumpRoad(0.1, length_m=2.0, start_m=0.0, side="left").profile([1.0])
    >>> float(left[0]), float(right[0])
    (0.1, 0.0)
    """

    height_m: float
    length_m: float = 5.0
    speed_mps: float = 10.0
    start_m: float = 1.0
    side: str = "both"
    allow_implausible: InitVar[bool] = False  # not a field: accept values outside PLAUSIBLE (research)

    def __post_init__(self, allow_implausible: bool = False) -> None:
        self.height_m = check_number("road.height_m", self.height_m, whole=True)
        self.length_m = check_number("road.length_m", self.length_m, lo=0.0, whole=True)
        self.speed_mps = check_number("road.speed_mps", self.speed_mps, lo=0.0, whole=True)
        self.start_m = check_number("road.start_m", self.start_m, whole=True)
        self.side = _side(self.side)
        _plausible(self, "bump", allow_implausible)

    def _phase(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = (np.asarray(x) - self.start_m) / self.length_m
        inside = (s >= 0) & (s <= 1)
        return 2 * np.pi * s, inside

    def profile(self, x):
        ph, inside = self._phase(x)
        return _by_side(self.side, np.where(inside, 0.5 * self.height_m * (1 - np.cos(ph)), 0.0))

    def slope(self, x):
        ph, inside = self._phase(x)
        k = np.pi * self.height_m / self.length_m
        return _by_side(self.side, np.where(inside, k * np.sin(ph), 0.0))

    def check_run(self, duration_s: float, dt_s: float, wheelbase_m: float) -> None:
        """Refuse a bump shorter than :data:`MIN_STEPS` road steps ``speed_mps * dt_s``.

        Parameters
        ----------
        duration_s, dt_s, wheelbase_m : float
            As :meth:`Road.check_run`.

        Raises
        ------
        ParameterError
            A bad argument, or the bump shorter than :data:`MIN_STEPS` road steps.
        """
        super().check_run(duration_s, dt_s, wheelbase_m)
        _resolved("road bump: length_m", self.length_m, self.speed_mps, dt_s, MIN_STEPS)


@checked_init
@dataclass
class SineRoad(Road):
    """``amplitude sin(2 pi x / wavelength)`` for ``x >= 0``, flat before.

    Attributes
    ----------
    amplitude_m : float
        Amplitude (m).
    wavelength_m : float
        Wavelength (m), > 0; the excitation frequency is ``speed_mps / wavelength_m`` (Hz).
    speed_mps : float
        Forward speed (m/s), > 0.
    side : str
        ``"both"``, ``"left"`` or ``"right"``: the track(s) carrying the feature; the other is flat.

    Raises
    ------
    ParameterError
        An amplitude that is not a finite number, a wavelength or speed not > 0, a bad side.

    Examples
    --------
    >>> left, _ = SineRoad(0.01, wavelength_m=8.0).profile([2.0])
    >>> round(float(left[0]), 6)
    0.01
    """

    amplitude_m: float
    wavelength_m: float = 10.0
    speed_mps: float = 10.0
    side: str = "both"
    allow_implausible: InitVar[bool] = False  # not a field: accept values outside PLAUSIBLE (research)

    def __post_init__(self, allow_implausible: bool = False) -> None:
        self.amplitude_m = check_number("road.amplitude_m", self.amplitude_m, whole=True)
        self.wavelength_m = check_number("road.wavelength_m", self.wavelength_m, lo=0.0, whole=True)
        self.speed_mps = check_number("road.speed_mps", self.speed_mps, lo=0.0, whole=True)
        self.side = _side(self.side)
        _plausible(self, "sine", allow_implausible)

    def profile(self, x):
        x = np.asarray(x)
        return _by_side(self.side, np.where(x >= 0, self.amplitude_m * np.sin(2 * np.pi * x
                                                                              / self.wavelength_m), 0.0))

    def slope(self, x):
        x = np.asarray(x)
        k = 2 * np.pi / self.wavelength_m
        return _by_side(self.side, np.where(x >= 0, self.amplitude_m * k * np.cos(k * x), 0.0))

    def check_run(self, duration_s: float, dt_s: float, wheelbase_m: float) -> None:
        """Refuse a wavelength shorter than :data:`MIN_STEPS` road steps ``speed_mps * dt_s``.

        Parameters
        ----------
        duration_s, dt_s, wheelbase_m : float
            As :meth:`Road.check_run`.

        Raises
        ------
        ParameterError
            A bad argument, or the wavelength shorter than :data:`MIN_STEPS` road steps.
        """
        super().check_run(duration_s, dt_s, wheelbase_m)
        _resolved("road sine: wavelength_m", self.wavelength_m, self.speed_mps, dt_s, MIN_STEPS)


@checked_init
@dataclass
class StepRoad(Road):
    """A step of ``height_m`` (negative: a pothole) at ``start_m``, back to zero after ``length_m``
    (``length_m = 0``: it never comes back). Each edge is a half-cosine ramp ``ramp_m`` long, since
    a true step has infinite road velocity.

    Attributes
    ----------
    height_m : float
        Step height (m); negative: a pothole.
    start_m : float
        Where the first edge starts (m from the front axle at t = 0).
    length_m : float
        Distance (m) from the first edge to the second, >= 0; 0: the road stays at ``height_m``.
    ramp_m : float
        Length of each half-cosine edge (m), > 0.
    speed_mps : float
        Forward speed (m/s), > 0.
    side : str
        ``"both"``, ``"left"`` or ``"right"``: the track(s) carrying the feature; the other is flat.

    Raises
    ------
    ParameterError
        A height or start that is not a finite number, a negative length, a ramp or speed not > 0,
        a bad side.

    Examples
    --------
    >>> left, _ = StepRoad(-0.05, start_m=1.0, length_m=0.5).profile([1.25])
    >>> float(left[0])  # inside the pothole
    -0.05
    """

    height_m: float
    start_m: float = 1.0
    length_m: float = 0.0
    ramp_m: float = 0.05
    speed_mps: float = 10.0
    side: str = "both"
    allow_implausible: InitVar[bool] = False  # not a field: accept values outside PLAUSIBLE (research)

    def __post_init__(self, allow_implausible: bool = False) -> None:
        self.height_m = check_number("road.height_m", self.height_m, whole=True)
        self.start_m = check_number("road.start_m", self.start_m, whole=True)
        self.length_m = check_number("road.length_m", self.length_m, whole=True)
        if self.length_m < 0:
            raise ParameterError(f"road.length_m = {self.length_m!r}: must be >= 0 (0: no return)")
        self.ramp_m = check_number("road.ramp_m", self.ramp_m, lo=0.0, whole=True)
        self.speed_mps = check_number("road.speed_mps", self.speed_mps, lo=0.0, whole=True)
        self.side = _side(self.side)
        _plausible(self, "step", allow_implausible)

    def _edge(self, x, x0):
        s = np.clip((np.asarray(x) - x0) / self.ramp_m, 0.0, 1.0)
        h = 0.5 * (1 - np.cos(np.pi * s))
        dh = np.where((s > 0) & (s < 1), 0.5 * np.pi / self.ramp_m * np.sin(np.pi * s), 0.0)
        return h, dh

    def _h(self, x):
        h, dh = self._edge(x, self.start_m)
        if self.length_m > 0:
            h2, dh2 = self._edge(x, self.start_m + self.length_m)
            h, dh = h - h2, dh - dh2
        return self.height_m * h, self.height_m * dh

    def profile(self, x):
        return _by_side(self.side, self._h(x)[0])

    def slope(self, x):
        return _by_side(self.side, self._h(x)[1])

    def check_run(self, duration_s: float, dt_s: float, wheelbase_m: float) -> None:
        """Refuse an edge ramp (or a pothole) shorter than :data:`MIN_STEPS` road steps.

        Parameters
        ----------
        duration_s, dt_s, wheelbase_m : float
            As :meth:`Road.check_run`.

        Raises
        ------
        ParameterError
            A bad argument, or an edge ramp or a pothole shorter than :data:`MIN_STEPS` road steps.
        """
        super().check_run(duration_s, dt_s, wheelbase_m)
        _resolved("road step: ramp_m", self.ramp_m, self.speed_mps, dt_s, MIN_STEPS)
        if self.length_m > 0:
            _resolved("road step: length_m", self.length_m, self.speed_mps, dt_s, MIN_STEPS)


def _profile_integral(x: np.ndarray, h: np.ndarray, slope: np.ndarray, cum: np.ndarray,
                      q: np.ndarray) -> np.ndarray:
    """The integral of the piecewise-linear profile (x, h) from x[0] to each q (held flat outside)."""
    below, above = q < x[0], q > x[-1]
    k = np.clip(np.searchsorted(x, q, side="right") - 1, 0, x.size - 2)
    d = np.clip(q, x[0], x[-1]) - x[k]
    inside = cum[k] + h[k] * d + 0.5 * slope[k] * d * d
    return np.where(below, (q - x[0]) * h[0], np.where(above, cum[-1] + (q - x[-1]) * h[-1], inside))


@checked_init
@dataclass
class ProfileRoad(Road):
    """Tracks given at points ``x_m`` (strictly increasing), linear between them.

    The road must cover the run (:meth:`check_run`): it must reach ``speed_mps * duration_s``, and
    either start at or behind the rear axle (``x_m[0] <= -wheelbase_m``) or start at height 0 on
    both tracks, in which case the road before its first point is flat at 0 (a level lead-in, the
    car's own rest position). Nothing is ever extrapolated past the last point for a run.
    :meth:`from_csv` reads ``x_m,left_m,right_m`` files.

    Attributes
    ----------
    x_m : ndarray
        Distances along the road (m), strictly increasing, at least 2.
    left_m, right_m : ndarray
        Track heights (m) at ``x_m``, finite.
    speed_mps : float
        Forward speed (m/s), > 0.
    path : str or None
        The CSV file the road was read from (:meth:`from_csv`), for messages and provenance.
    sha256 : str or None
        The SHA-256 of that file's bytes.

    Raises
    ------
    ParameterError
        Arrays of unequal length or fewer than 2 rows, a non-finite value (its row named), ``x_m``
        not strictly increasing, a speed not > 0.

    Examples
    --------
    >>> import numpy as np
    >>> r = ProfileRoad(np.array([0.0, 10.0]), np.array([0.0, 0.1]), np.array([0.0, 0.0]))
    >>> round(float(r.profile([5.0])[0][0]), 6)
    0.05
    """

    x_m: np.ndarray
    left_m: np.ndarray
    right_m: np.ndarray
    speed_mps: float = 10.0
    path: str | None = None  # the CSV it was read from (from_csv), for messages and provenance
    sha256: str | None = None  # of that file's bytes
    allow_implausible: InitVar[bool] = False  # not a field: accept values outside PLAUSIBLE (research)

    def __post_init__(self, allow_implausible: bool = False) -> None:
        self.speed_mps = check_number("road.speed_mps", self.speed_mps, lo=0.0, whole=True)
        _plausible(self, "csv", allow_implausible)
        x, left, right = (check_array(n, v, finite=False) for n, v in (("x_m", self.x_m), ("left_m", self.left_m),
                                                                         ("right_m", self.right_m)))
        if x.ndim != 1 or x.size < 2 or left.shape != x.shape or right.shape != x.shape:
            raise ParameterError(f"{self._name()}: needs at least 2 rows of x_m, left_m, right_m of"
                                 f" equal length")
        for name, v in (("x_m", x), ("left_m", left), ("right_m", right)):
            bad = np.flatnonzero(~np.isfinite(v))
            if bad.size:
                raise ParameterError(f"{self._name()}: {name} at row {bad[0] + 1} is {float(v[bad[0]])!r};"
                                     f" every value must be a finite number")
        steps = np.flatnonzero(np.diff(x) <= 0)
        if steps.size:
            raise ParameterError(f"{self._name()}: x_m must increase strictly; row {steps[0] + 2} has"
                                 f" x_m = {float(x[steps[0] + 1])!r} after {float(x[steps[0]])!r}")
        self.x_m, self.left_m, self.right_m = x, left, right
        dx = np.diff(x)
        self._slopes = (np.diff(left) / dx, np.diff(right) / dx)

    def _name(self) -> str:
        return f"road file {self.path!r}" if self.path is not None else "road profile"

    def profile(self, x):
        x = np.asarray(x)
        return np.interp(x, self.x_m, self.left_m), np.interp(x, self.x_m, self.right_m)

    def slope(self, x):
        x = np.asarray(x)
        idx = np.clip(np.searchsorted(self.x_m, x, side="right") - 1, 0, self.x_m.size - 2)
        inside = (x >= self.x_m[0]) & (x < self.x_m[-1])
        return tuple(np.where(inside, s[idx], 0.0) for s in self._slopes)  # type: ignore[return-value]

    def describe(self) -> dict[str, Any]:
        """The file (path, sha256) or ``arrays``, the row count and the x range it covers.

        Returns
        -------
        dict
            ``kind``, ``source`` (``csv`` or ``arrays``), ``path`` and ``sha256`` for a file,
            ``rows``, ``x_first_m``, ``x_last_m``, ``speed_mps``.
        """
        out: dict[str, Any] = {"kind": "ProfileRoad", "source": "csv" if self.path is not None else "arrays"}
        if self.path is not None:
            out["path"] = self.path
            out["sha256"] = self.sha256
        out.update(rows=int(self.x_m.size), x_first_m=float(self.x_m[0]), x_last_m=float(self.x_m[-1]),
                   speed_mps=self.speed_mps)
        return out

    def check_run(self, duration_s: float, dt_s: float, wheelbase_m: float) -> None:
        """Refuse a run whose wheels leave the profile: past its end, or before its start when it
        does not start at height 0 (see the class docstring).

        Parameters
        ----------
        duration_s, dt_s, wheelbase_m : float
            As :meth:`Road.check_run`.

        Raises
        ------
        ParameterError
            A bad argument, or a run past the profile's end, a feature shorter than one road step
            (beyond :data:`CSV_STEP_TOLERANCE_M`), or a start ahead of the rear wheels at a height other than 0.
        """
        super().check_run(duration_s, dt_s, wheelbase_m)
        v = self.speed_mps
        need = v * duration_s
        x0, x1 = float(self.x_m[0]), float(self.x_m[-1])
        if x1 < need - _TOL * max(1.0, need):
            longest = (f"the longest run it covers at {v:g} m/s is {_down(x1 / v)} s" if x1 > 0
                       else "it covers no run (it ends before x = 0)")
            raise ParameterError(
                f"{self._name()} ends at x = {x1:g} m, but this run needs x up to {need:g} m (speed {v:g} m/s"
                f" x duration {duration_s:g} s); {longest}; a road is never extended past its last point")
        dev, at = self._step_deviation(v * dt_s, -wheelbase_m, need)
        if dev > CSV_STEP_TOLERANCE_M:
            dt_ok = dt_s
            while dt_ok > dt_s * 1e-6 and self._step_deviation(v * dt_ok, -wheelbase_m, need)[0] > CSV_STEP_TOLERANCE_M:
                dt_ok /= 2
            raise ParameterError(
                f"{self._name()} changes by {dev:.3g} m from its own average over one road step (speed x dt ="
                f" {v:g} m/s x {dt_s:g} s = {v * dt_s:g} m) near x = {at:g} m: a feature shorter than the"
                f" step, which the run cannot resolve (at most {CSV_STEP_TOLERANCE_M:g} m is allowed); smooth"
                f" the profile there, or use dt <= {_down(dt_ok)} s")
        l0, r0 = float(self.left_m[0]), float(self.right_m[0])
        if x0 > -wheelbase_m + _TOL * max(1.0, wheelbase_m) and (l0 != 0.0 or r0 != 0.0):
            raise ParameterError(
                f"{self._name()} starts at x = {x0:g} m at height left {l0:g} m, right {r0:g} m, but the rear"
                f" wheels start at x = {-wheelbase_m:g} m (the wheelbase behind the front axle); start the"
                f" profile at x <= {-wheelbase_m:g} m, or at height 0 on both tracks (the road before the"
                f" first point is then level at 0)")

    def _step_deviation(self, step_m: float, x_lo: float, x_hi: float) -> tuple[float, float]:
        """Largest |h - mean of h over one road step| at the profile's points in [x_lo, x_hi], both
        tracks, and where: the part of the road a step of ``step_m`` cannot see. Exact for the
        piecewise-linear profile (its integral is piecewise quadratic)."""
        x = self.x_m
        sel = (x >= x_lo - step_m) & (x <= x_hi + step_m)
        if not np.any(sel):
            return 0.0, float(x[0])
        pts = x[sel]
        worst, where = 0.0, float(pts[0])
        for h in (self.left_m, self.right_m):
            seg = np.diff(x)
            slope = np.diff(h) / seg
            cum = np.concatenate([[0.0], np.cumsum(0.5 * (h[1:] + h[:-1]) * seg)])
            integral = functools.partial(_profile_integral, x, h, slope, cum)
            mean = (integral(pts + 0.5 * step_m) - integral(pts - 0.5 * step_m)) / step_m
            dev = np.abs(h[sel] - mean)
            i = int(np.argmax(dev))
            if dev[i] > worst:
                worst, where = float(dev[i]), float(pts[i])
        return worst, where

    @classmethod
    def from_csv(cls, path: str | Path, speed_mps: float = 10.0, *, allow_implausible: bool = False) -> ProfileRoad:
        """Read a UTF-8 CSV with columns ``x_m,left_m,right_m`` (a header row is required).

        Parameters
        ----------
        path : str or Path
            The file; its sha256 is kept for :meth:`describe`.
        speed_mps : float
            Vehicle speed (m/s).
        allow_implausible : bool
            Accept a speed outside its plausible range (research).

        Returns
        -------
        ProfileRoad
            With ``path`` and ``sha256`` of the file.

        Raises
        ------
        ParameterError
            An unreadable, non-UTF-8 or binary file, a wrong header, a row that is not three
            numbers, or values :class:`ProfileRoad` refuses.
        """
        speed_mps = check_number("road.speed_mps", speed_mps, lo=0.0, whole=True)  # before reading anything
        name = str(check_path("path", path))
        where = f"road file {name!r}"
        from suspension.inputs import read_input

        raw = read_input(path, "road")  # a regular file of bounded size: never /dev/zero, never a FIFO
        if b"\0" in raw:
            raise ParameterError(f"{where}: is a binary file (it has NUL bytes); a road file is a text CSV"
                                 f" x_m,left_m,right_m")
        try:
            text = raw.decode("utf-8-sig")  # -sig: a spreadsheet's byte-order mark is not a header
        except UnicodeDecodeError as exc:
            raise ParameterError(f"{where}: is not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset"
                                 f" {exc.start}); a road file is a UTF-8 CSV x_m,left_m,right_m") from None
        reader = csv.reader(io.StringIO(text, newline=""))
        try:
            rows = list(reader)
        except csv.Error as exc:
            raise ParameterError(f"{where}: line {reader.line_num} is not valid CSV ({exc})") from None
        need = ["x_m", "left_m", "right_m"]
        if not rows or [c.strip() for c in rows[0]] != need:
            got = ",".join(rows[0]) if rows else "(empty file)"
            got = got if len(got) <= 60 else got[:57] + "..."
            raise ParameterError(f"{where}: header must be x_m,left_m,right_m, got {got!r}")
        data = []
        for i, row in enumerate(rows[1:], start=2):
            if not row or all(not c.strip() for c in row):
                continue
            if len(row) != 3:
                raise ParameterError(f"{where}: line {i} has {len(row)} fields, needs 3")
            try:  # the one number reader: no '1_0' (Python's float reads it as 10), nothing beyond a float
                data.append([parse_number(f"{where}: line {i}: {col}", c) for col, c in zip(need, row, strict=True)])
            except ParameterError as exc:
                if not all(DECIMAL_TEXT.fullmatch(c.strip()) for c in row):
                    shown = ",".join(row)
                    shown = shown if len(shown) <= 60 else shown[:57] + "..."
                    raise ParameterError(f"{where}: line {i} is {shown!r}; each field must be {NUMBER_RULE}") from None
                raise exc from None
        if len(data) < 2:
            raise ParameterError(f"{where}: needs at least 2 data rows")
        arr = np.array(data)
        return cls(arr[:, 0], arr[:, 1], arr[:, 2], speed_mps=speed_mps, path=name,
                   sha256=hashlib.sha256(raw).hexdigest(), allow_implausible=allow_implausible)


# The road's grid depends only on (class, seed, dx, band): memoized per process, so a worker that
# runs many scenarios on a few seeds (any speed, any length) filters each block once. Pure functions
# of their arguments; the arrays are returned read-only.
@functools.lru_cache(maxsize=8)
def _iso_filter(road_class: str, dx_m: float, n_min: float, n_max: float, half: int) -> np.ndarray:
    """The zero-phase FIR filter (2 half + 1 taps) that shapes white noise to the class's PSD."""
    nd = 8 * half  # design grid: 4x finer in n than the filter resolves
    n = np.fft.rfftfreq(nd, d=dx_m)
    band = (n >= n_min) & (n <= n_max)
    gain = np.zeros_like(n)
    gain[band] = np.sqrt(ISO_CLASSES[road_class] * (n[band] / N0) ** -2 / (2 * dx_m))
    k = np.fft.irfft(gain, nd)
    k = np.concatenate([k[-half:], k[:half + 1]])  # taps d = -H..H, centred: zero phase
    r = np.abs(np.arange(-half, half + 1)) / half
    k *= np.where(r <= 0.5, 1.0, 0.5 * (1 + np.cos(2 * np.pi * (r - 0.5))))  # Tukey, alpha 0.5
    k.flags.writeable = False
    return k


def next_fast_len_real(n: int) -> int:
    """The smallest 5-smooth number (2^a 3^b 5^c) >= ``n``: the FFT length scipy.fft.next_fast_len
    picks for a real transform.

    Examples
    --------
    >>> next_fast_len_real(65537 + 131072 - 1)
    196608
    """
    if n <= 6:
        return max(n, 1)
    best = 1 << (n - 1).bit_length()  # a power of two is always a candidate
    p5 = 1
    while p5 < best:
        p35 = p5
        while p35 < best:
            # the smallest power of two that lifts p35 to n or beyond
            q = p35 << max(0, (-(-n // p35) - 1).bit_length())
            best = min(best, q)
            p35 *= 3
        p5 *= 5
    return best


def fft_convolve_valid(a: np.ndarray, k: np.ndarray) -> np.ndarray:
    """``scipy.signal.fftconvolve(a, k, mode="valid")`` for 1-D ``a`` at least as long as ``k``,
    with numpy's FFT at scipy's FFT length (the same pocketfft arithmetic, so the same bits),
    without importing scipy.signal (~1 s), which a sweep worker would otherwise pay.

    Examples
    --------
    >>> fft_convolve_valid(np.array([1.0, 2.0, 3.0, 4.0]), np.array([1.0, 1.0])).round(12).tolist()
    [3.0, 5.0, 7.0]
    """
    na, nk = a.size, k.size
    full = na + nk - 1
    n = next_fast_len_real(full)
    conv = np.fft.irfft(np.fft.rfft(a, n) * np.fft.rfft(k, n), n)[:full]
    m = na - nk + 1
    start = (full - m) // 2
    return conv[start:start + m].copy()


def _iso_noise(seed: int, track: int, q: int, size: int) -> np.ndarray:
    seq = np.random.SeedSequence(seed, spawn_key=(track, q + 1))
    return np.random.default_rng(seq).standard_normal(size)


@functools.lru_cache(maxsize=32)
def _iso_block(road_class: str, seed: int, dx_m: float, n_min: float, n_max: float, half: int,
               j: int) -> np.ndarray:
    """Grid heights (2, 2 half) of output block ``j`` of both tracks, unramped."""
    b = 2 * half
    k = _iso_filter(road_class, dx_m, n_min, n_max, half)
    out = np.empty((2, b))
    for t in range(2):
        seg = np.concatenate([_iso_noise(seed, t, q, b) for q in (j - 1, j, j + 1)])[b - half:2 * b + half]
        out[t] = fft_convolve_valid(seg, k)
    out.flags.writeable = False
    return out


@checked_init
@dataclass
class ISO8608Road(Road):
    """A random road of an ISO 8608 class (A-H): displacement PSD ``Gd(n0) (n/n0)^-2``,
    ``n0 = 0.1`` cycle/m, between ``n_min`` and ``n_max``; left and right tracks independent.

    Generator (deterministic for a given class, seed, ``dx_m``, ``n_min``, ``n_max``): unit white
    noise on a ``dx_m`` grid, drawn in blocks of ``B`` points, block ``q`` of track ``t`` (0 left,
    1 right) from ``np.random.SeedSequence(seed, spawn_key=(t, q + 1))``, through a zero-phase FIR
    filter of ``2H + 1`` points (``H >= 4 / (n_min dx_m)``, a power of two; Tukey-windowed) whose
    gain is ``sqrt(Gd(n) / (2 dx_m))`` in the band and 0 outside, so the one-sided PSD of the
    result is ``Gd(n)``; linear between grid points. The height at ``x`` depends only on the noise
    within ``H dx_m`` of it: it does not depend on the road's length, and the road never runs out.
    It is made block by block as the run reaches it.

    Ramp-in: the heights are multiplied by a window that is 0 for ``x <= 0`` and rises as a half
    cosine to 1 at ``x = ramp_m``, and the slope is that product's derivative, so both axles start
    on level road (height and slope 0 under every wheel at ``t = 0``; the rear axle, behind
    ``x = 0``, rolls on level road for its first ``a + b`` metres).

    ``length_m = None`` (the default): as long as any run needs. A number: the road is that long,
    and :meth:`check_run` refuses a run past it.

    Attributes
    ----------
    road_class : str
        ISO 8608 class ``"A"`` ... ``"H"``; ``Gd(n0)`` is :data:`ISO_CLASSES` (m^3), 16e-6 for A, x4 per class.
    speed_mps : float
        Forward speed (m/s), > 0.
    seed : int
        Seed of the noise, >= 0; the same seed gives the same road.
    length_m : float or None
        Road length (m), or ``None``: as long as the run needs.
    dx_m : float
        Grid step of the generated heights (m), > 0.
    n_min, n_max : float
        Band of spatial frequencies (cycle/m), ``0 < n_min < n_max <= 1 / (2 dx_m)``.
    ramp_m : float
        Length of the ramp-in window (m), > 0.

    Raises
    ------
    ParameterError
        An unknown class, a seed that is not a whole number >= 0, a length, grid, band or ramp not a
        finite number > 0, ``n_min >= n_max``, ``n_max`` above the grid's Nyquist frequency, or a band
        whose filter would exceed ``2^20`` points.

    Examples
    --------
    Class C over 10 km: the RMS height is close to the PSD's integral over the band,
    ``sqrt(Gd(n0) n0^2 (1/n_min - 1/n_max)) = 0.0152`` m:

    >>> import numpy as np
    >>> r = ISO8608Road("C", seed=1)
    >>> left, right = r.profile(np.arange(20.0, 10020.0, 0.02))
    >>> round(float(np.std(left)), 3)
    0.015
    >>> bool(r.profile([0.0])[0][0] == 0.0 == r.profile([0.0])[1][0])  # the ramp-in: level at x = 0
    True
    >>> bool(ISO8608Road("C", seed=1).profile([20.0])[0][0] == left[0])  # same seed, same road
    True
    """

    road_class: str = "C"
    speed_mps: float = 10.0
    seed: int = 0
    length_m: float | None = None
    dx_m: float = 0.02
    n_min: float = 0.011
    n_max: float = 10.0
    ramp_m: float = 20.0
    allow_implausible: InitVar[bool] = False  # not a field: accept values outside PLAUSIBLE (research)
    _MAX_HALF = 1 << 20  # largest filter half-length, points

    def __post_init__(self, allow_implausible: bool = False) -> None:
        if not isinstance(self.road_class, str) or self.road_class not in ISO_CLASSES:
            raise ParameterError(f"road.road_class = {self.road_class!r}: must be one of"
                                 f" {', '.join(ISO_CLASSES)}")
        self.speed_mps = check_number("road.speed_mps", self.speed_mps, lo=0.0, whole=True)
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ParameterError(f"road.seed = {self.seed!r}: must be a whole number >= 0")
        self.seed = int(self.seed)
        if self.length_m is not None:
            self.length_m = check_number("road.length_m", self.length_m, lo=0.0, whole=True)
        self.dx_m = check_number("road.dx_m", self.dx_m, lo=0.0, whole=True)
        self.n_min = check_number("road.n_min", self.n_min, lo=0.0, whole=True)
        self.n_max = check_number("road.n_max", self.n_max, lo=0.0, whole=True)
        self.ramp_m = check_number("road.ramp_m", self.ramp_m, lo=0.0, whole=True)
        _plausible(self, "iso8608", allow_implausible)
        if self.n_min >= self.n_max:
            raise ParameterError(f"road.n_min = {self.n_min!r}: must be < n_max = {self.n_max!r}")
        if self.length_m is not None and self.ramp_m > self.length_m:
            raise ParameterError(f"road.ramp_m = {self.ramp_m!r}: longer than the road (length_m ="
                                 f" {self.length_m:g} m);"
                                 " the road fades in from level over ramp_m, so it must be <= length_m")
        nyquist = 0.5 / self.dx_m
        if self.n_max > nyquist * (1 + _TOL):
            raise ParameterError(f"road.n_max = {self.n_max!r}: must be <= 1/(2 dx_m) = {nyquist:g} cycle/m,"
                                 f" the grid's Nyquist frequency (dx_m = {self.dx_m!r})")
        if 4.0 / (self.n_min * self.dx_m) > self._MAX_HALF:
            raise ParameterError(f"road.n_min x road.dx_m = {self.n_min * self.dx_m:g}: the generator's"
                                 f" filter would exceed {self._MAX_HALF} points; must be >="
                                 f" {4.0 / self._MAX_HALF:.3g}")

    @property
    def _half(self) -> int:
        return 1 << max(4, math.ceil(math.log2(4.0 / (self.n_min * self.dx_m))))

    def _filter(self) -> np.ndarray:
        return _iso_filter(self.road_class, self.dx_m, self.n_min, self.n_max, self._half)

    def _block(self, j: int) -> np.ndarray:
        """Grid heights of output block ``j`` (points ``j B .. (j+1) B - 1``), both tracks, unramped."""
        return _iso_block(self.road_class, self.seed, self.dx_m, self.n_min, self.n_max, self._half, j)

    def _raw(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Unramped heights (2, ...) and slopes (2, ...) at ``x`` (x < 0 reads the grid at 0)."""
        x = np.maximum(np.asarray(x, dtype=float), 0.0)
        if x.size == 0:
            return np.zeros((2,) + x.shape), np.zeros((2,) + x.shape)
        u = x / self.dx_m
        i0 = np.floor(u).astype(np.int64)
        frac = u - i0
        b = 2 * self._half
        j0, j1 = int(i0.min()) // b, (int(i0.max()) + 1) // b
        grid = np.concatenate([self._block(j) for j in range(j0, j1 + 1)], axis=1)
        i0 = i0 - j0 * b
        g0, g1 = grid[:, i0], grid[:, i0 + 1]
        return g0 + (g1 - g0) * frac, (g1 - g0) / self.dx_m

    def _window(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = np.clip(np.asarray(x, dtype=float) / self.ramp_m, 0.0, 1.0)
        w = 0.5 * (1 - np.cos(np.pi * s))
        dw = np.where((s > 0) & (s < 1), 0.5 * np.pi / self.ramp_m * np.sin(np.pi * s), 0.0)
        return w, dw

    def profile(self, x):
        h, _ = self._raw(x)
        w, _ = self._window(x)
        return w * h[0], w * h[1]

    def slope(self, x):
        h, dh = self._raw(x)
        w, dw = self._window(x)
        return dw * h[0] + w * dh[0], dw * h[1] + w * dh[1]  # product rule: d(w h)/dx

    def describe(self) -> dict[str, Any]:
        """Class, Gd(n0), seed, length (``None``: as long as the run needs), grid, band, ramp, generator.

        Returns
        -------
        dict
            JSON-ready: the fields, ``gd_n0_m3``, ``n0_cycle_per_m``, the generator's description and
            its block and filter sizes (points), enough to make the same road again.
        """
        return {"kind": "ISO8608Road", "road_class": self.road_class,
                "gd_n0_m3": ISO_CLASSES[self.road_class], "n0_cycle_per_m": N0, "seed": self.seed,
                "length_m": self.length_m, "dx_m": self.dx_m, "n_min": self.n_min, "n_max": self.n_max,
                "ramp_m": self.ramp_m, "speed_mps": self.speed_mps,
                "generator": "white noise (numpy SeedSequence(seed, spawn_key=(track, block + 1)), PCG64)"
                             " through a zero-phase FIR, sqrt(Gd/(2 dx)) in band",
                "block_points": 2 * self._half, "filter_points": 2 * self._half + 1}

    def check_run(self, duration_s: float, dt_s: float, wheelbase_m: float) -> None:
        """Refuse a run past ``length_m``, a ramp shorter than :data:`MIN_STEPS` road steps, and a
        road step so long that the shortest wavelength ``1/n_max`` gets fewer than 2 steps (it would alias).

        Parameters
        ----------
        duration_s, dt_s, wheelbase_m : float
            As :meth:`Road.check_run`.

        Raises
        ------
        ParameterError
            A bad argument, or a run past ``length_m``, a ramp shorter than :data:`MIN_STEPS` road steps, or
            ``1/n_max`` shorter than 2 road steps.
        """
        super().check_run(duration_s, dt_s, wheelbase_m)
        v = self.speed_mps
        need = v * duration_s
        if self.length_m is not None and self.length_m < need - _TOL * max(1.0, need):
            raise ParameterError(
                f"road iso8608:{self.road_class} is length_m = {self.length_m:g} m long, but this run needs x up to"
                f" {need:g} m (speed {v:g} m/s x duration {duration_s:g} s); the longest run it covers at"
                f" {v:g} m/s is {_down(self.length_m / v)} s; set length_m >= {need:g} or leave it out (as long"
                f" as the run needs)")
        _resolved(f"road iso8608:{self.road_class}: ramp_m", self.ramp_m, v, dt_s, MIN_STEPS)
        _resolved(f"road iso8608:{self.road_class}: shortest wavelength 1/n_max", 1.0 / self.n_max, v, dt_s, 2)


def preset(name: str, speed_mps: float | None = None, *, allow_implausible: bool = False) -> BumpRoad:
    """The paper's bumps: ``mild`` (0.03 m) and ``malevolent`` (0.12 m), 5 m long, at 10 m/s.

    Parameters
    ----------
    name : str
        ``mild`` or ``malevolent`` (:data:`PRESETS`).
    speed_mps : float, optional
        Another speed (m/s).
    allow_implausible : bool
        Accept a speed outside its plausible range (research).

    Returns
    -------
    BumpRoad

    Raises
    ------
    ParameterError
        An unknown preset.

    Examples
    --------
    >>> preset("malevolent").height_m
    0.12
    """
    if not isinstance(name, str) or name not in PRESETS:
        raise ParameterError(f"road = {name!r}: unknown preset; allowed: {', '.join(PRESETS)}")
    kw = dict(PRESETS[name])
    if speed_mps is not None:
        kw["speed_mps"] = speed_mps
    return BumpRoad(**kw, allow_implausible=allow_implausible)


_CLASSES = {"bump": BumpRoad, "sine": SineRoad, "step": StepRoad, "iso8608": ISO8608Road}
_FORMS = ("a preset (mild, malevolent), iso8608:A..H[,key=value...], bump:/sine:/step:key=value,... or a CSV file"
          " x_m,left_m,right_m")


def _spec_items(spec: str, kind: str, items: list[str]) -> dict[str, Any]:
    """``key=value`` items of a spec: known keys only, each once, each with a value."""
    allowed = SPEC_KEYS[kind]
    keys = f"{kind} keys: {', '.join(allowed)}"
    kw: dict[str, Any] = {}
    for item in items:
        key, eq, val = (s.strip() for s in item.partition("="))
        if not eq:
            raise ParameterError(f"road = {spec!r}: {item.strip()!r} must be key=value; {keys}")
        if key not in allowed:
            raise ParameterError(f"road = {spec!r}: unknown key {key!r}; {keys}")
        if key in kw:
            raise ParameterError(f"road = {spec!r}: {key} is given twice; give each key once")
        if not val:
            raise ParameterError(f"road = {spec!r}: {key} has no value; give {key}=VALUE")
        if key == "side":
            kw[key] = _side(val)
        else:
            if not DECIMAL_TEXT.fullmatch(val):
                raise ParameterError(f"road = {spec!r}: {key} = {val!r} must be {NUMBER_RULE}")
            kw[key] = parse_number(f"road.{key}", val)  # names road.<key>: nan, inf, beyond a float, denormal
    return kw


def parse_road(spec: str, speed_mps: float | None = None, seed: int = 0,
               duration_s: float | None = None, *, allow_implausible: bool = False) -> Road:
    """Turn a command-line road spec into a :class:`Road`.

    Parameters
    ----------
    spec : str
        ``mild`` | ``malevolent`` | ``iso8608:C`` or ``iso8608:C,length_m=2000,dx_m=0.02`` |
        ``bump:height_m=0.05,length_m=3`` | ``sine:amplitude_m=0.01,wavelength_m=8`` |
        ``step:height_m=-0.05,length_m=0.5`` | a CSV path. The keys each kind takes are
        :data:`SPEC_KEYS` (the first of bump, sine, step is required); each key once.
    speed_mps : float, optional
        Vehicle speed (m/s); default the road's own (10 m/s). A spec may give ``speed_mps`` instead,
        not both.
    seed : int
        Seed of an ISO 8608 road (the spec takes none, so it is set in one place).
    duration_s : float, optional
        The run's duration (s): an ISO road without ``length_m`` is then made
        ``speed * duration_s + ISO_MARGIN_M`` long (without it: as long as any run needs).
    allow_implausible : bool
        Accept numbers outside their plausible range (``PLAUSIBLE["road.<kind>.<field>"]`` of
        :mod:`suspension.model.params`), for research; the config's ``[research]`` table.

    Returns
    -------
    Road

    Raises
    ------
    ParameterError
        One line naming the spec (or argument), the bad part and what is allowed.

    Examples
    --------
    >>> parse_road("bump:height_m=0.05,length_m=3").describe()["height_m"]
    0.05
    >>> parse_road("iso8608:C", seed=1, duration_s=2.0).speed_mps
    10.0
    >>> parse_road("bump:height_m=-inf")
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: road.height_m = -inf: must be a finite number
    """
    if speed_mps is not None:
        # for every kind, before any file is read
        speed_mps = check_number("road.speed_mps", speed_mps, lo=0.0, whole=True)
    if duration_s is not None:
        duration_s = _seconds("duration", duration_s)
    if not isinstance(spec, str):
        raise ParameterError(f"road = {spec!r}: must be a string naming {_FORMS}")
    spec = spec.strip()
    if spec in PRESETS:
        return preset(spec, speed_mps, allow_implausible=allow_implausible)
    kind, colon, rest = spec.partition(":")
    if kind in PRESETS and colon:  # mild:speed_mps=20
        key, eq, val = rest.partition("=")
        if key.strip() != "speed_mps" or not eq or "," in val:
            raise ParameterError(f"road = {spec!r}: a preset takes one key, {kind}:speed_mps=<m/s>")
        if speed_mps is not None:
            raise ParameterError(f"road = {spec!r}: speed_mps is given in the spec and as the speed"
                                 f" argument ({speed_mps:g}); give it once")
        try:
            value = parse_number("road.speed_mps", val)
        except ParameterError as exc:
            raise ParameterError(f"road = {spec!r}: {exc}") from None
        return preset(kind, check_number("road.speed_mps", value, lo=0.0, whole=True),
                      allow_implausible=allow_implausible)
    if kind in _CLASSES:
        items = rest.split(",") if rest.strip() else []
        if kind == "iso8608":
            if not items or "=" in items[0] or not items[0].strip():
                raise ParameterError(f"road = {spec!r}: give the class first, iso8608:A..H, then any of"
                                     f" key=value; iso8608 keys: {', '.join(SPEC_KEYS['iso8608'])}"
                                     f" (the seed is the seed argument, --seed)")
            cls_letter, items = items[0].strip(), items[1:]
        if kind != "iso8608" and not items:
            raise ParameterError(f"road = {spec!r}: give {kind}:key=value,...; {kind} keys:"
                                 f" {', '.join(SPEC_KEYS[kind])} ({', '.join(_REQUIRED[kind])} required)")
        kw = _spec_items(spec, kind, items)
        for req in _REQUIRED[kind]:
            if req not in kw:
                raise ParameterError(f"road = {spec!r}: {req} is required; {kind} keys: {', '.join(SPEC_KEYS[kind])}")
        if speed_mps is not None:
            if "speed_mps" in kw:
                raise ParameterError(f"road = {spec!r}: speed_mps is given in the spec and as the speed"
                                     f" argument ({speed_mps:g}); give it once")
            kw["speed_mps"] = speed_mps
        if kind == "iso8608":
            road: Road = ISO8608Road(road_class=cls_letter, seed=seed, **kw, allow_implausible=allow_implausible)
            if duration_s is not None and road.length_m is None:
                length = road.speed_mps * duration_s + ISO_MARGIN_M
                if "ramp_m" not in kw:  # the default fade-in is part of any road, however short the run
                    length = max(length, road.ramp_m)
                elif road.ramp_m > length:
                    raise ParameterError(
                        f"road.ramp_m = {road.ramp_m!r}: longer than the road this run covers ({length:g} m: speed"
                        f" x duration + {ISO_MARGIN_M:g} m), so the run would see only the fade-in from level;"
                        f" give ramp_m <= {length:g} m")
                road = dataclasses.replace(road, length_m=length)
            return road
        return _CLASSES[kind](**kw, allow_implausible=allow_implausible)
    if spec.lower().endswith(".csv") or (spec and Path(spec).exists()):
        return ProfileRoad.from_csv(spec, speed_mps=speed_mps if speed_mps is not None else 10.0,
                                    allow_implausible=allow_implausible)
    raise ParameterError(f"road = {spec!r}: not {_FORMS}")
