"""Road profiles and the per-corner road inputs they make.

A road is a pair of track profiles (left, right) over distance ``x`` (m) travelled at a constant
``speed_mps``. At ``t = 0`` the front axle is at ``x = 0`` and the rear axle at ``x = -(a+b)``, so
the rear wheels see the front ones' road ``(a+b)/V`` later. Corners FR and RR run on the right
track, FL and RL on the left.

Kinds: :class:`BumpRoad` (1 - cos), the presets ``mild`` and ``malevolent``
(:func:`preset`), :class:`ISO8608Road` (random, seeded), :class:`SineRoad`, :class:`StepRoad`
(step or pothole with smoothed edges), and :class:`ProfileRoad` (a user CSV
``x_m,left_m,right_m``). :func:`parse_road` turns a command-line spec into a road.
"""

from __future__ import annotations

import csv
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .params import ParameterError

__all__ = ["Road", "BumpRoad", "SineRoad", "StepRoad", "ISO8608Road", "ProfileRoad", "preset",
           "parse_road", "PRESETS", "ISO_CLASSES"]

SIDES = ("both", "left", "right")
# ISO 8608 geometric-mean displacement PSD at n0 = 0.1 cycle/m, m^3, classes A..H.
ISO_CLASSES = {k: 16e-6 * 4.0 ** i for i, k in enumerate("ABCDEFGH")}
# The paper gives only the heights (0.03 m, 0.12 m); length, speed and start are our choice.
PRESETS = {
    "mild": dict(height_m=0.03, length_m=5.0, speed_mps=10.0, start_m=1.0),
    "malevolent": dict(height_m=0.12, length_m=5.0, speed_mps=10.0, start_m=1.0),
}


def _positive(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or value <= 0:
        raise ParameterError(f"road.{name} = {value!r}: must be a finite number > 0")
    return float(value)


def _finite(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ParameterError(f"road.{name} = {value!r}: must be a finite number")
    return float(value)


def _side(value: str) -> str:
    if value not in SIDES:
        raise ParameterError(f"road.side = {value!r}: must be one of {', '.join(SIDES)}")
    return value


class Road(ABC):
    """Base class: two track profiles over distance, driven at ``speed_mps``."""

    speed_mps: float

    @abstractmethod
    def profile(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Left and right track heights (m) at distances ``x`` (m)."""

    @abstractmethod
    def slope(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """d(height)/dx of the left and right tracks at ``x``."""

    def corner_inputs(self, t: np.ndarray, wheelbase_m: float) -> tuple[np.ndarray, np.ndarray]:
        """Road displacement (m) and velocity (m/s) under each corner: two arrays ``(len(t), 4)``."""
        t = np.asarray(t, dtype=float)
        xf = self.speed_mps * t
        xr = xf - wheelbase_m
        lf, rf = self.profile(xf)
        lr, rr = self.profile(xr)
        slf, srf = self.slope(xf)
        slr, srr = self.slope(xr)
        disp = np.stack([rf, lf, rr, lr], axis=-1)
        vel = self.speed_mps * np.stack([srf, slf, srr, slr], axis=-1)
        return disp, vel

    def describe(self) -> dict:
        return {"kind": type(self).__name__, **{k: v for k, v in vars(self).items()
                                                 if not k.startswith("_")}}

    def check_run(self, duration_s: float, dt_s: float, wheelbase_m: float) -> None:
        """Refuse (:class:`ParameterError`) a run of ``duration_s`` at step ``dt_s`` that this road
        cannot cover truthfully, for a car of wheelbase ``wheelbase_m``. The engines call it for
        every scenario before any work. Roads defined by a formula everywhere accept any run."""
        return None


def _by_side(side: str, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    zero = np.zeros_like(h)
    return (h if side in ("both", "left") else zero, h if side in ("both", "right") else zero)


@dataclass
class BumpRoad(Road):
    """A 1 - cos bump ``h/2 (1 - cos(2 pi (x - start)/length))`` on ``start <= x <= start+length``."""

    height_m: float
    length_m: float = 5.0
    speed_mps: float = 10.0
    start_m: float = 1.0
    side: str = "both"

    def __post_init__(self) -> None:
        self.height_m = _finite("height_m", self.height_m)
        self.length_m = _positive("length_m", self.length_m)
        self.speed_mps = _positive("speed_mps", self.speed_mps)
        self.start_m = _finite("start_m", self.start_m)
        self.side = _side(self.side)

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


@dataclass
class SineRoad(Road):
    """``amplitude sin(2 pi x / wavelength)`` for ``x >= 0``, flat before."""

    amplitude_m: float
    wavelength_m: float = 10.0
    speed_mps: float = 10.0
    side: str = "both"

    def __post_init__(self) -> None:
        self.amplitude_m = _finite("amplitude_m", self.amplitude_m)
        self.wavelength_m = _positive("wavelength_m", self.wavelength_m)
        self.speed_mps = _positive("speed_mps", self.speed_mps)
        self.side = _side(self.side)

    def profile(self, x):
        x = np.asarray(x)
        return _by_side(self.side, np.where(x >= 0, self.amplitude_m * np.sin(2 * np.pi * x
                                                                              / self.wavelength_m), 0.0))

    def slope(self, x):
        x = np.asarray(x)
        k = 2 * np.pi / self.wavelength_m
        return _by_side(self.side, np.where(x >= 0, self.amplitude_m * k * np.cos(k * x), 0.0))


@dataclass
class StepRoad(Road):
    """A step of ``height_m`` (negative: a pothole) at ``start_m``, back to zero after ``length_m``
    (``length_m = 0``: it never comes back). Each edge is a half-cosine ramp ``ramp_m`` long, since
    a true step has infinite road velocity."""

    height_m: float
    start_m: float = 1.0
    length_m: float = 0.0
    ramp_m: float = 0.05
    speed_mps: float = 10.0
    side: str = "both"

    def __post_init__(self) -> None:
        self.height_m = _finite("height_m", self.height_m)
        self.start_m = _finite("start_m", self.start_m)
        self.length_m = _finite("length_m", self.length_m)
        if self.length_m < 0:
            raise ParameterError(f"road.length_m = {self.length_m!r}: must be >= 0 (0: no return)")
        self.ramp_m = _positive("ramp_m", self.ramp_m)
        self.speed_mps = _positive("speed_mps", self.speed_mps)
        self.side = _side(self.side)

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


@dataclass
class ProfileRoad(Road):
    """Tracks given at points ``x_m`` (strictly increasing), linear between them, flat at the first
    value before and at the last value after."""

    x_m: np.ndarray
    left_m: np.ndarray
    right_m: np.ndarray
    speed_mps: float = 10.0
    source: str = field(default="arrays")

    def __post_init__(self) -> None:
        self.speed_mps = _positive("speed_mps", self.speed_mps)
        x, left, right = (np.asarray(v, dtype=float) for v in (self.x_m, self.left_m, self.right_m))
        if x.ndim != 1 or x.size < 2 or left.shape != x.shape or right.shape != x.shape:
            raise ParameterError(f"road profile {self.source}: needs at least 2 rows of x_m, left_m,"
                                 f" right_m of equal length")
        for name, v in (("x_m", x), ("left_m", left), ("right_m", right)):
            bad = np.flatnonzero(~np.isfinite(v))
            if bad.size:
                raise ParameterError(f"road profile {self.source}: {name} at row {bad[0] + 1} is"
                                     f" {v[bad[0]]!r}; every value must be a finite number")
        steps = np.flatnonzero(np.diff(x) <= 0)
        if steps.size:
            raise ParameterError(f"road profile {self.source}: x_m must increase strictly; row"
                                 f" {steps[0] + 2} has x_m = {x[steps[0] + 1]!r} after {x[steps[0]]!r}")
        self.x_m, self.left_m, self.right_m = x, left, right
        dx = np.diff(x)
        self._slopes = (np.diff(left) / dx, np.diff(right) / dx)

    def profile(self, x):
        x = np.asarray(x)
        return np.interp(x, self.x_m, self.left_m), np.interp(x, self.x_m, self.right_m)

    def slope(self, x):
        x = np.asarray(x)
        idx = np.clip(np.searchsorted(self.x_m, x, side="right") - 1, 0, self.x_m.size - 2)
        inside = (x >= self.x_m[0]) & (x < self.x_m[-1])
        return tuple(np.where(inside, s[idx], 0.0) for s in self._slopes)  # type: ignore[return-value]

    @classmethod
    def from_csv(cls, path: str | Path, speed_mps: float = 10.0) -> ProfileRoad:
        """Read columns ``x_m,left_m,right_m`` (a header row is required)."""
        path = Path(path)
        try:
            with path.open(newline="") as fh:
                rows = list(csv.reader(fh))
        except OSError as exc:
            raise ParameterError(f"road file {str(path)!r}: cannot be read ({exc.strerror})") from None
        need = ["x_m", "left_m", "right_m"]
        if not rows or [c.strip() for c in rows[0]] != need:
            got = ",".join(rows[0]) if rows else "(empty file)"
            raise ParameterError(f"road file {str(path)!r}: header must be x_m,left_m,right_m, got {got!r}")
        data = []
        for i, row in enumerate(rows[1:], start=2):
            if not row or all(not c.strip() for c in row):
                continue
            if len(row) != 3:
                raise ParameterError(f"road file {str(path)!r}: line {i} has {len(row)} fields, needs 3")
            try:
                data.append([float(c) for c in row])
            except ValueError:
                raise ParameterError(f"road file {str(path)!r}: line {i} is {','.join(row)!r}; each"
                                     f" field must be a number") from None
        if len(data) < 2:
            raise ParameterError(f"road file {str(path)!r}: needs at least 2 data rows")
        arr = np.array(data)
        return cls(arr[:, 0], arr[:, 1], arr[:, 2], speed_mps=speed_mps, source=repr(str(path)))


@dataclass
class ISO8608Road(Road):
    """A random road of an ISO 8608 class (A-H), displacement PSD ``Gd(n0) (n/n0)^-2``,
    ``n0 = 0.1`` cycle/m, between ``n_min`` and ``n_max``; left and right tracks independent.

    Made by summing the PSD's harmonics with random phases (an inverse FFT on a ``dx_m`` grid),
    so the same ``seed`` always gives the same road.
    """

    road_class: str = "C"
    speed_mps: float = 10.0
    seed: int = 0
    length_m: float = 500.0
    dx_m: float = 0.02
    n_min: float = 0.011
    n_max: float = 10.0

    def __post_init__(self) -> None:
        if self.road_class not in ISO_CLASSES:
            raise ParameterError(f"road.road_class = {self.road_class!r}: must be one of"
                                 f" {', '.join(ISO_CLASSES)}")
        self.speed_mps = _positive("speed_mps", self.speed_mps)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError(f"road.seed = {self.seed!r}: must be a whole number >= 0")
        self.length_m = _positive("length_m", self.length_m)
        self.dx_m = _positive("dx_m", self.dx_m)
        self.n_min = _positive("n_min", self.n_min)
        self.n_max = _positive("n_max", self.n_max)
        if self.n_min >= self.n_max:
            raise ParameterError(f"road.n_min = {self.n_min!r}: must be < n_max = {self.n_max!r}")
        lead = 20.0  # covers the rear axle, which starts behind x = 0
        n_pts = int(math.ceil((self.length_m + lead) / self.dx_m)) + 1
        n_fft = 1 << (n_pts - 1).bit_length()
        freqs = np.fft.rfftfreq(n_fft, d=self.dx_m)
        dn = freqs[1]
        gd = np.where((freqs >= self.n_min) & (freqs <= self.n_max),
                      ISO_CLASSES[self.road_class] * (np.maximum(freqs, 1e-12) / 0.1) ** -2, 0.0)
        amp = np.sqrt(2 * gd * dn)
        rng = np.random.default_rng(self.seed)
        tracks = []
        for _ in range(2):
            phase = rng.uniform(0, 2 * np.pi, freqs.size)
            tracks.append(np.fft.irfft(amp * np.exp(1j * phase), n=n_fft)[:n_pts] * n_fft / 2)
        x = -lead + self.dx_m * np.arange(n_pts)
        self._profile = ProfileRoad(x, tracks[0], tracks[1], speed_mps=self.speed_mps,
                                    source=f"iso8608:{self.road_class}")

    def profile(self, x):
        return self._profile.profile(x)

    def slope(self, x):
        return self._profile.slope(x)

    def describe(self) -> dict:
        return {"kind": "ISO8608Road", "road_class": self.road_class, "speed_mps": self.speed_mps,
                "seed": self.seed, "length_m": self.length_m}


def preset(name: str, speed_mps: float | None = None) -> BumpRoad:
    """The paper's bumps: ``mild`` (0.03 m) and ``malevolent`` (0.12 m), 5 m long, at 10 m/s."""
    if name not in PRESETS:
        raise ParameterError(f"road = {name!r}: unknown preset; allowed: {', '.join(PRESETS)}")
    kw = dict(PRESETS[name])
    if speed_mps is not None:
        kw["speed_mps"] = speed_mps
    return BumpRoad(**kw)


_KINDS = {"bump": BumpRoad, "sine": SineRoad, "step": StepRoad}


def parse_road(spec: str, speed_mps: float | None = None, seed: int = 0) -> Road:
    """Turn a command-line road spec into a :class:`Road`.

    ``mild`` | ``malevolent`` | ``iso8608:C`` | ``bump:height_m=0.05,length_m=3`` |
    ``sine:amplitude_m=0.01,wavelength_m=8`` | ``step:height_m=-0.05,length_m=0.5`` | a CSV path.
    """
    if spec in PRESETS:
        return preset(spec, speed_mps)
    if spec.startswith("iso8608:"):
        kw: dict = {"road_class": spec.split(":", 1)[1], "seed": seed}
        if speed_mps is not None:
            kw["speed_mps"] = speed_mps
        return ISO8608Road(**kw)
    kind, _, rest = spec.partition(":")
    if kind in _KINDS and rest:
        kw = {}
        for item in rest.split(","):
            key, eq, val = item.partition("=")
            if not eq:
                raise ParameterError(f"road = {spec!r}: {item!r} must be key=value")
            kw[key.strip()] = val.strip() if key.strip() == "side" else _number(spec, key, val)
        if speed_mps is not None:
            kw.setdefault("speed_mps", speed_mps)
        try:
            return _KINDS[kind](**kw)
        except TypeError as exc:
            raise ParameterError(f"road = {spec!r}: {exc}") from None
    if spec.lower().endswith(".csv") or Path(spec).exists():
        return ProfileRoad.from_csv(spec, speed_mps=speed_mps if speed_mps is not None else 10.0)
    raise ParameterError(f"road = {spec!r}: not a preset (mild, malevolent), iso8608:A..H,"
                         f" bump:/sine:/step:key=value,... or a CSV file")


def _number(spec: str, key: str, val: str) -> float:
    try:
        return float(val)
    except ValueError:
        raise ParameterError(f"road = {spec!r}: {key} = {val!r} must be a number") from None
