"""A compiled (numba) path for the full closed loop: PDC outer controller, four hydraulic
actuators under ARC or backstepping, bump stops and tyre lift-off, RK4, parallel over scenarios.

It computes exactly what :func:`suspension.simulation.engine.simulate` computes for that combination (a test
holds them within 1e-9 relative); :func:`simulate` there stays the general, readable reference.
numba is an optional dependency, imported lazily: without it, :func:`available` is False and
callers use the numpy engine.

It validates a batch with the numpy engine's :func:`suspension.simulation.engine.validate_batch` (the same
refusals, in the same order) and stops a diverged scenario the same way: the kernel checks each
new state against :func:`suspension.simulation.engine.divergence_bounds`, freezes a scenario that fails and
records the step; its metrics are then ``None`` and its status says when and why.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np

from suspension.actuators.hydraulic import HydraulicInnerLoop
from suspension.controllers.pdc import PDCController
from suspension.exceptions import ParameterError
from suspension.model.batch import CarBatch
from suspension.model.params import CORNERS, VehicleParams
from suspension.model.road import Road
from suspension.simulation.engine import _reason, _RoadSampler, divergence_bounds, validate_batch
from suspension.simulation.metrics import wk_sos
from suspension.simulation.results import SIGNAL_UNITS, Failure, Results

__all__ = ["available", "simulate_fast", "RECORDED", "METRIC_KEYS"]

RECORDED = ("body_accel", "deflection", "tyre_deflection", "road", "force", "force_desired", "tyre_load",
            "heave_accel", "pitch_accel", "roll_accel")
_BYTES_PER_SAMPLE = 8 * (8 * 4 + 7 * 4 + 3)  # the kernel's (T,N,8,4) record and its copy in Results


def available() -> bool:
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


@functools.cache
def _run_block():
    """The compiled kernel (numba imported on first use)."""
    from suspension.simulation import _fastkernels

    return _fastkernels.run_block


def simulate_fast(vehicle: VehicleParams | Sequence[VehicleParams], road: Road | Sequence[Road],
                  controller: PDCController, inner: HydraulicInnerLoop, *, duration_s: float = 3.0,
                  dt_s: float = 1e-3, block_steps: int = 50, record: bool = True,
                  labels: Sequence[str] | None = None,
                  check_stability: bool = True) -> Results | dict[str, object]:
    """The closed loop of ``controller`` and ``inner`` on a batch, compiled.

    Parameters
    ----------
    vehicle, road : one for all scenarios or one per scenario, as :func:`suspension.simulation.engine.simulate`.
    controller, inner : a :class:`PDCController` and a :class:`HydraulicInnerLoop` without valve lag.
    duration_s, dt_s : simulated time and RK4 step (s).
    block_steps : steps per compiled call (roads are sampled per block).
    record : return the signals in :data:`RECORDED`; otherwise metrics on the fly.
    labels : one name per scenario.
    check_stability : refuse a ``dt_s`` above RK4's limit (:mod:`suspension.model.stability`).

    Returns
    -------
    Results or dict
        :class:`Results` with the signals in :data:`RECORDED` (and ``failures``) when ``record``;
        otherwise ``{"x", "s", "metrics", "status"}``: final plant and actuator states (a
        diverged scenario's frozen at its last good step), per scenario the metrics (``None``
        for a scenario that diverged) and ``"ok"`` or why it stopped. Memory independent of the
        number of steps.

    Raises
    ------
    ParameterError
        A bad batch (:func:`suspension.simulation.engine.validate_batch`), before any work.
    """
    if not available():
        raise ParameterError("the compiled path needs numba (pip install numba); use engine.simulate")
    if not isinstance(controller, PDCController) or not isinstance(inner, HydraulicInnerLoop):
        raise ParameterError("the compiled path covers a PDC/LQR/H-inf outer loop with a hydraulic inner loop")
    if inner.lag:
        raise ParameterError("the compiled path has no valve lag; use engine.simulate")
    batch = validate_batch(vehicle, road, inner, duration_s=duration_s, dt_s=dt_s, labels=labels,
                           block_steps=block_steps, bytes_per_sample=_BYTES_PER_SAMPLE if record else 0,
                           check_stability=check_stability)
    n, n_steps, car = batch.n, batch.n_steps, batch.car
    sampler = _RoadSampler(batch.roads, car)
    kern = _run_block()
    p, g = inner.p, inner.g
    act = np.array([p.q1_m4, p.q2, p.theta, p.theta_nominal, p.theta_min, p.theta_max, p.kf, p.supply_pressure_pa,
                    p.piston_area_m2, p.spool_limit_m, inner.force_limit_n, inner._wc, g.c1, g.eta, g.epsilon1,
                    g.force_ref_n, inner._r_min, inner._r_max, g.robust_gain_max_per_s])
    law = 0 if inner.law == "arc" else 1
    mem = controller.membership
    mlow, mhigh, mcos = (mem.low_m, mem.high_m, mem.shape == "cosine") if mem else (0.0, 1.0, True)
    gains = np.ascontiguousarray(controller.gains)
    rules = np.ascontiguousarray(controller.rules, dtype=float)
    x = np.zeros((n, 14))
    s = inner.initial_state(n)
    total = n_steps + 1
    rec = np.empty((total, n, 8, 4)) if record else np.empty((1, 1, 8, 4))
    lim = np.ascontiguousarray(car.limit[:, 0])
    kbs = np.ascontiguousarray(car.k_bs[:, 0])
    cbs = np.ascontiguousarray(car.c_bs[:, 0])
    floor = np.ascontiguousarray(np.maximum(car.tyre_floor, -1e300))
    sos = wk_sos(dt_s)
    cm = np.zeros((n, 4, 14))
    bm = np.zeros((n, 8))
    wkz = np.zeros((n, 5, sos.shape[0], 2))
    prev_on = np.zeros((n, 4), dtype=np.bool_)
    bnd = divergence_bounds()
    bounds = np.array([bnd["deflection_m"], bnd["tyre_deflection_m"], bnd["angle_rad"], bnd["rate"]])
    fail = np.full(n, -1, dtype=np.int64)  # index of the first bad sample; -1 while ok
    bad = np.zeros((n, 14 + 16 + 4))  # the bad state and the road under it, for the reason
    for b0 in range(0, total, block_steps):
        b1 = min(b0 + block_steps, total)
        tk = dt_s * np.arange(b0, b1)  # no time axis of the whole run: record=False needs none
        grid = np.concatenate([tk[:, None], tk[:, None] + 0.5 * dt_s, tk[:, None] + dt_s], axis=1)
        disp, _ = sampler(grid.ravel())
        disp = np.array(disp.reshape(b1 - b0, 3, n, 4), order="C")  # writable: one compiled signature
        kern(x, s, b0, b1 - b0, total, dt_s, disp, car.T, car.inv_body, car.inv_mu,
             car.k_s, car.c_s, car.k_t, lim, kbs, cbs, floor, act, law, gains, rules, mlow, mhigh, mcos,
             gains.shape[2] == 18, controller.force_limit_n, car.static_tyre, rec, record,
             sos, cm, bm, wkz, prev_on, not record, bounds, fail, bad)
    failures: list[Failure | None] = [
        None if fail[b] < 0 else Failure(fail[b] * dt_s, _reason(bad[b, :14], bad[b, 14:30], car.T[b], bad[b, 30:]))
        for b in range(n)]
    if not record:
        metrics = _metric_dicts(cm, bm, total, dt_s, car)
        return {"x": x, "s": s,
                "metrics": [None if f is not None else m for f, m in zip(failures, metrics, strict=True)],
                "status": ["ok" if f is None else str(f) for f in failures]}
    for b in np.flatnonzero(fail >= 0):  # a stopped scenario has no samples from its failure on
        rec[fail[b]:, b] = np.nan
    names = RECORDED
    sig = {names[k]: rec[:, :, k, :].copy() for k in range(7)}
    sig["heave_accel"] = rec[:, :, 7, 0].copy()
    sig["pitch_accel"] = rec[:, :, 7, 1].copy()
    sig["roll_accel"] = rec[:, :, 7, 2].copy()
    return Results(dt_s * np.arange(total), sig, {k: SIGNAL_UNITS[k] for k in sig}, batch.labels,
                   meta={"controller": controller.name, "inner": inner.name, "dt_s": dt_s, "duration_s": duration_s,
                         "rattle_limit_m": car.limit[:, 0].tolist(), "static_tyre_load_n": car.static_tyre.tolist(),
                         "engine": "numba", "corners": list(CORNERS)},
                   failures=failures)


def _metric_dicts(cm: np.ndarray, bm: np.ndarray, total: int, dt: float, car: CarBatch) -> list[dict[str, float]]:
    """The streaming accumulators as :func:`suspension.simulation.metrics.metrics` names them."""
    out = []
    for b in range(cm.shape[0]):
        m: dict[str, float] = {}
        for i, c in enumerate(CORNERS):
            for q, name in enumerate(("body_accel", "deflection", "tyre_deflection", "force")):
                m[f"rms_{name}_{c}"] = float(np.sqrt(cm[b, i, 2 * q] / total))
                m[f"peak_{name}_{c}"] = float(cm[b, i, 2 * q + 1])
            m[f"wk_rms_body_accel_{c}"] = float(np.sqrt(cm[b, i, 12] / total))
            m[f"vdv_body_accel_{c}"] = float((cm[b, i, 13] * dt) ** 0.25)
            m[f"peak_deflection_ratio_{c}"] = float(cm[b, i, 3] / car.limit[b, 0])
            m[f"bumpstop_contacts_{c}"] = int(cm[b, i, 10])
            m[f"dynamic_tyre_load_ratio_{c}"] = float(np.sqrt(cm[b, i, 8] / total) / car.static_tyre[b, i])
            m[f"time_tyre_off_s_{c}"] = float(cm[b, i, 9] * dt)
            m[f"force_rms_{c}"] = m[f"rms_force_{c}"]
            m[f"force_peak_{c}"] = m[f"peak_force_{c}"]
            m[f"actuator_energy_j_{c}"] = float(cm[b, i, 11])
        for k, name in enumerate(("heave_accel", "pitch_accel", "roll_accel")):
            m[f"rms_{name}"] = float(np.sqrt(bm[b, 2 * k] / total))
            m[f"peak_{name}"] = float(bm[b, 2 * k + 1])
        m["wk_rms_heave_accel"] = float(np.sqrt(bm[b, 6] / total))
        m["vdv_heave_accel"] = float((bm[b, 7] * dt) ** 0.25)
        m["rattle_limit_m"] = float(car.limit[b, 0])
        m["bumpstop_contacts_total"] = int(sum(m[f"bumpstop_contacts_{c}"] for c in CORNERS))
        m["actuator_energy_j_total"] = float(sum(m[f"actuator_energy_j_{c}"] for c in CORNERS))
        out.append(m)
    return out


def _metric_keys() -> tuple[str, ...]:
    class _Car:  # the names do not depend on the values
        limit = np.ones((1, 1))
        static_tyre = np.ones((1, 4))
    return tuple(_metric_dicts(np.zeros((1, 4, 14)), np.zeros((1, 8)), 1, 1e-3, _Car())[0])  # type: ignore[arg-type]


METRIC_KEYS = _metric_keys()  # the metrics a study table holds, in this order
