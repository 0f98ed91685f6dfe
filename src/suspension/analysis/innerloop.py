"""Inner-loop analyses: force tracking under a wrong theta (the paper's Fig. 6) and the
desired -> actual force frequency response by sine-sweep simulation (Fig. 7)."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from suspension.actuators.hydraulic import HydraulicInnerLoop
from suspension.controllers.base import Observation
from suspension.model.batch import CarBatch
from suspension.model.params import Config
from suspension.model.road import BumpRoad, preset
from suspension.simulation.engine import simulate
from suspension.simulation.results import Results

__all__ = ["SineForce", "tracking_study", "frequency_response", "fit_sine", "sweep_frequencies", "DEFAULT_POINTS",
           "MAX_POINTS"]

#: Frequencies of the sine sweep by default (Fig. 7: 0.1-10 Hz, log-spaced).
DEFAULT_POINTS = 100
#: Most frequencies of one sweep (each is a simulated scenario per mass and valve lag).
MAX_POINTS = 1000
#: Frequencies share a batch while the longest run they need is at most this times the shortest.
_GROUP_RATIO = 1.3


class SineForce:
    """Outer 'controller' commanding ``amplitude sin(2 pi f t)`` at all four corners, with one
    frequency per scenario of the batch.

    Parameters
    ----------
    freq_hz : ndarray
        One frequency (Hz) per scenario.
    amplitude_n : float
        Force amplitude (N).

    Examples
    --------
    >>> import numpy as np
    >>> from suspension.controllers.base import Observation
    >>> obs = Observation(0.25, np.zeros((1, 14)), np.zeros((1, 4)), np.zeros((1, 4)), np.zeros((1, 4)))
    >>> SineForce(np.array([1.0]), 100.0)(obs, None).round(6).tolist()
    [[100.0, 100.0, 100.0, 100.0]]
    """

    name = "sine"

    def __init__(self, freq_hz: np.ndarray, amplitude_n: float) -> None:
        self.freq_hz = np.asarray(freq_hz, dtype=float)
        self.amplitude_n = amplitude_n

    def __call__(self, obs: Observation, car: CarBatch) -> np.ndarray:
        """The commanded force at ``obs.t``, the same at every corner.

        Parameters
        ----------
        obs : Observation
            Only its time ``t`` (s) is used.
        car : CarBatch
            Unused (the command ignores the car).

        Returns
        -------
        ndarray
            (N, 4) forces (N), N the number of frequencies.
        """
        u = self.amplitude_n * np.sin(2 * np.pi * self.freq_hz * obs.t)
        return np.repeat(u[:, None], 4, axis=1)

    def rate(self, obs: Observation, car: CarBatch) -> np.ndarray:
        """The commanded force's time derivative (N/s). A controller that gives ``rate`` is a
        command signal of time alone: the engine evaluates force and rate at each RK4 stage's time
        and, on the continuous command path, the inner loop follows them exactly, so the measured
        response is the inner loop's, not a command filter's.

        Parameters
        ----------
        obs : Observation
            Only ``obs.t`` (s) is used.
        car : CarBatch
            Unused (the signal does not depend on the car).

        Returns
        -------
        ndarray
            (N, 4) the rate at ``obs.t``, the same at all four corners.
        """
        w = 2 * np.pi * self.freq_hz
        return np.repeat((self.amplitude_n * w * np.cos(w * obs.t))[:, None], 4, axis=1)

    def command_signal(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The force and its rate at many times at once: what :meth:`__call__` and :meth:`rate` give
        at each of ``t``, the same numbers. The engine uses it to run a block of steps per compiled
        call (the command does not depend on the state).

        Parameters
        ----------
        t : ndarray
            (T,) times (s).

        Returns
        -------
        tuple of ndarray
            Force (N) and rate (N/s), (T, N, 4) each.

        Examples
        --------
        >>> f, r = SineForce(np.array([1.0]), 100.0).command_signal(np.array([0.0, 0.25]))
        >>> f.shape, f[1].round(6).tolist(), round(float(r[0, 0, 0]), 3)
        ((2, 1, 4), [[100.0, 100.0, 100.0, 100.0]], 628.319)
        """
        t = np.asarray(t, dtype=float)[:, None]
        w = 2 * np.pi * self.freq_hz
        u = self.amplitude_n * np.sin(w[None, :] * t)
        du = self.amplitude_n * w[None, :] * np.cos(w[None, :] * t)
        shape = (t.shape[0], self.freq_hz.size, 4)
        return np.broadcast_to(u[:, :, None], shape), np.broadcast_to(du[:, :, None], shape)


def _errors(res: Results, i: int = 0) -> dict[str, float]:
    """Scenario ``i``'s tracking errors over all four corners' samples together (N)."""
    e = res["force"][:, i] - res["force_desired"][:, i]
    ef = res["force"][:, i] - res["force_filtered"][:, i]
    return {"rms_error_n": float(np.sqrt(np.mean(e ** 2))), "peak_error_n": float(np.abs(e).max()),
            "rms_error_filtered_n": float(np.sqrt(np.mean(ef ** 2))),
            "peak_error_filtered_n": float(np.abs(ef).max()),
            "rms_desired_n": float(np.sqrt(np.mean(res["force_desired"][:, i] ** 2)))}


def tracking_study(cfg: Config, controller, theta_factor: float = 1.4, road: str = "mild",
                   duration_s: float = 3.0, dt_s: float = 1e-3) -> dict[str, Any]:
    """ARC against backstepping force tracking when the plant's theta is ``theta_factor`` times
    the nominal one both are designed with (the paper's Fig. 6).

    Parameters
    ----------
    cfg : Config
        Car, actuator and ARC gains; the plant's ``actuator.theta`` is replaced.
    controller : OuterController
        The outer controller commanding the forces (e.g. from :func:`suspension.registry.make_controller`).
    theta_factor : float
        Plant theta over the nominal theta the laws assume.
    road : str
        A road preset (:func:`suspension.model.road.preset`).
    duration_s, dt_s : float
        Simulated time and RK4 step (s).

    Returns
    -------
    dict
        ``runs`` (law -> Results) and ``errors`` (law -> RMS and peak of actual minus desired
        force and of actual minus the filtered command, over all corners, N).

    Raises
    ------
    DivergedError
        A run diverged (it has no errors to report).

    Examples
    --------
    >>> from suspension.controllers.base import PassiveController
    >>> from suspension.model.params import Config
    >>> out = tracking_study(Config(), PassiveController(), duration_s=0.05)
    >>> sorted(out["errors"])
    ['arc', 'backstepping']
    """
    act = replace(cfg.actuator, theta=cfg.actuator.theta_nominal * theta_factor)
    out: dict[str, Any] = {"theta_factor": theta_factor, "road": road, "runs": {}, "errors": {}}
    for law in ("backstepping", "arc"):
        res = simulate(cfg.vehicle, preset(road), controller, HydraulicInnerLoop(act, cfg.arc, law),
                       duration_s=duration_s, dt_s=dt_s, labels=[law])
        res.check()  # a diverged run has no errors to report, only its failure
        out["runs"][law] = res
        out["errors"][law] = _errors(res)
    return out


def fit_sine(t: np.ndarray, y: np.ndarray, freq_hz: float) -> complex:
    """Least-squares phasor of ``y`` at ``freq_hz`` (with an offset): ``y ~ Re(P e^{i w t}) + c``.

    Parameters
    ----------
    t, y : ndarray
        Samples (s) and values.
    freq_hz : float
        The frequency of the phasor (Hz).

    Returns
    -------
    complex
        ``P``: amplitude ``abs(P)``, phase ``angle(P)``.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0.0, 1.0, 201)
    >>> p = fit_sine(t, 2.0 * np.cos(2 * np.pi * 3.0 * t + 0.5) + 1.0, 3.0)
    >>> round(abs(p), 6), round(float(np.angle(p)), 6)
    (2.0, 0.5)
    """
    w = 2 * np.pi * freq_hz
    M = np.column_stack([np.cos(w * t), -np.sin(w * t), np.ones_like(t)])
    a, b, _ = np.linalg.lstsq(M, y, rcond=None)[0]
    return complex(a, b)


def sweep_frequencies(points: int = DEFAULT_POINTS, fmin_hz: float = 0.1, fmax_hz: float = 10.0) -> np.ndarray:
    """The sine sweep's frequencies: ``points`` log-spaced from ``fmin_hz`` to ``fmax_hz`` (both included).

    Parameters
    ----------
    points : int
        2 .. :data:`MAX_POINTS` (``inner-loop frequency --points``).
    fmin_hz, fmax_hz : float
        The band (Hz), ``0 < fmin_hz < fmax_hz``.

    Returns
    -------
    ndarray

    Raises
    ------
    ParameterError
        ``points`` not a whole number in range (named ``--points``).

    Examples
    --------
    >>> sweep_frequencies(3).tolist()
    [0.1, 1.0, 10.0]
    """
    from suspension.validation import check_number

    n = check_number("--points", points, lo=2.0, hi=float(MAX_POINTS), strict=False, integer=True, whole=True)
    return np.geomspace(fmin_hz, fmax_hz, int(n))


def _duration_groups(freqs: np.ndarray, settle_s: float, periods: int) -> list[np.ndarray]:
    """Indices of ``freqs`` in batches of similar run length (settling plus ``periods`` periods of
    the batch's lowest frequency): a 10 Hz sine is not run for the 20 s a 0.1 Hz one needs."""
    order = np.argsort(-freqs, kind="stable")
    groups: list[list[int]] = []
    top = None
    for i in order:
        need = settle_s + periods / freqs[i]
        if top is None or need > _GROUP_RATIO * top:
            groups.append([])
            top = need
        groups[-1].append(int(i))
    return [np.array(g) for g in groups]


def frequency_response(cfg: Config, masses_kg=(1300.0, 1500.0), freqs_hz=None, law: str = "arc",
                       amplitude_n: float = 1000.0, dt_s: float = 1e-3, settle_s: float = 3.0,
                       periods: int = 2, on_block=None, valve_lags_s=None) -> dict[str, Any]:
    """Desired -> actual force of the whole nonlinear loop (car on a flat road, hydraulic actuator
    under ``law``), by simulating one sine per frequency and mass and fitting the last ``periods``
    whole periods (the paper's Fig. 7).

    Frequencies are run in batches of similar length: each batch runs ``settle_s`` plus ``periods``
    periods of its lowest frequency (rounded up to whole steps), so every sine settles at least
    ``settle_s`` before the fitted periods.

    Parameters
    ----------
    cfg : Config
        Car, actuator and ARC gains; the sprung mass is replaced by each of ``masses_kg``.
    masses_kg : sequence of float
        Sprung masses (kg).
    freqs_hz : array-like, optional
        Frequencies (Hz); default :func:`sweep_frequencies` (:data:`DEFAULT_POINTS` from 0.1 to 10 Hz).
    law : str
        ``arc`` or ``backstepping``.
    amplitude_n : float
        Desired force amplitude (N).
    dt_s, settle_s : float
        RK4 step and settling time before the fitted periods (s).
    periods : int
        Whole periods fitted.
    on_block : callable, optional
        Progress callback ``(done, total)`` over the whole sweep.
    valve_lags_s : sequence of float, optional
        Servo-valve time constants (s) to sweep, each in place of ``actuator.valve_time_constant_s``
        (e.g. ``(0, actuator.datasheet_valve_time_constant_s)``: the loop without and with the
        valve); default only the configured one.

    Returns
    -------
    dict
        ``freq_hz``, ``law``, ``amplitude_n``, ``command_path`` and ``curves``:
        ``"m = <mass> kg"`` (with ``valve_lags_s``: ``"m = <mass> kg, no valve lag"``,
        ``"m = <mass> kg, valve lag 2.2 ms"``) -> (magnitude in dB, phase in degrees).

    Raises
    ------
    ParameterError
        A bad law or batch; DivergedError when a run diverged.

    Examples
    --------
    >>> from suspension.model.params import Config
    >>> fr = frequency_response(Config(), masses_kg=(1500.0,), freqs_hz=[5.0], settle_s=0.1, periods=1)
    >>> list(fr["curves"])
    ['m = 1500 kg']
    """
    freqs = sweep_frequencies() if freqs_hz is None else np.asarray(freqs_hz, dtype=float)
    if valve_lags_s is not None:
        out: dict[str, Any] = {}
        n_lags = len(valve_lags_s)
        for j, tau in enumerate(valve_lags_s):
            c = replace(cfg, actuator=replace(cfg.actuator, valve_time_constant_s=float(tau)))
            cb = None if on_block is None else (
                lambda done, total, _j=j: on_block(_j * total + done, n_lags * total))
            fr = frequency_response(c, masses_kg, freqs, law, amplitude_n, dt_s, settle_s, periods, cb)
            tag = f"valve lag {tau * 1e3:g} ms" if tau > 0 else "no valve lag"
            curves = out.setdefault("curves", {})
            out.update({k: v for k, v in fr.items() if k != "curves"})
            curves.update({f"{k}, {tag}": v for k, v in fr["curves"].items()})
        return out
    n_m = len(masses_kg)
    mag = np.empty((n_m, freqs.size))
    ph = np.empty((n_m, freqs.size))
    groups = _duration_groups(freqs, settle_s, periods)
    # a whole number of steps (the engine refuses a run that would end between two), at least this long
    steps = [math.ceil((settle_s + periods / freqs[g].min()) / dt_s - 1e-6) for g in groups]
    work = [len(g) * k for g, k in zip(groups, steps, strict=True)]
    scale, done_before = 1000, [0]
    flat = BumpRoad(0.0)
    for g, n_steps, w in zip(groups, steps, work, strict=True):
        f = freqs[g]
        vehicles = [replace(cfg.vehicle, sprung_mass_kg=float(m)) for m in masses_kg for _ in f]
        f_all = np.tile(f, n_m)
        cb = None
        if on_block is not None:
            def cb(done: int, total: int, _w=w) -> None:
                on_block(int(scale * (done_before[0] + _w * done / total) / sum(work)), scale)
        res = simulate(vehicles, flat, SineForce(f_all, amplitude_n), HydraulicInnerLoop(cfg.actuator, cfg.arc, law),
                       duration_s=dt_s * n_steps, dt_s=dt_s, on_block=cb)
        res.check()  # no phasor of a run that diverged
        done_before[0] += w
        t = res.time_s
        for k, fk in enumerate(f_all):
            sel = t >= t[-1] - periods / fk
            pd = fit_sine(t[sel], res["force_desired"][sel, k, 0], fk)
            pa = fit_sine(t[sel], res["force"][sel, k, 0], fk)
            h = pa / pd
            mag[k // f.size, g[k % f.size]] = 20 * np.log10(abs(h))
            ph[k // f.size, g[k % f.size]] = np.degrees(np.angle(h))
    return {"freq_hz": freqs, "law": law, "amplitude_n": amplitude_n, "command_path": cfg.actuator.command_path,
            "curves": {f"m = {m:g} kg": (mag[i], ph[i]) for i, m in enumerate(masses_kg)}}
