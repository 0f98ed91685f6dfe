"""The fused compiled path: a PDC-form outer controller inside the compiled loop.

:func:`simulate_fast` runs :func:`suspension.core.run_fused` (one compiled call per
block of steps, parallel over scenarios) through the driver :func:`suspension.simulation.run.simulate_fused`:
the same physics, recorded signals and streamed metrics as every other run, since the models
exist once, in :mod:`suspension.core`. Vehicle, inner loop (hydraulic under ARC or
backstepping, with or without valve lag, or ideal) and controller may each be one for all or one
per scenario; they enter the batch as the kernels' parameter records.

It validates a batch with :func:`suspension.simulation.engine.validate_batch` (the same refusals,
in the same order, as the numpy engine) and stops a diverged scenario as the engine does (the
kernels' divergence bounds, :func:`suspension.simulation.engine.divergence_bounds`): frozen at its
last good step, its samples NaN from the failure on, its metrics ``None`` and its status saying
when and why.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from suspension import core as K
from suspension.actuators.base import IdealActuator
from suspension.actuators.hydraulic import HydraulicInnerLoop
from suspension.controllers.base import PassiveController
from suspension.controllers.pdc import PDCController
from suspension.exceptions import ParameterError
from suspension.model.params import CORNERS, VehicleParams
from suspension.model.road import Road
from suspension.simulation.engine import kernel_failures, validate_batch
from suspension.simulation.names import metric_table
from suspension.simulation.results import Results
from suspension.simulation.run import block_steps_for, simulate_fused

__all__ = ["simulate_fast", "RECORDED", "METRIC_KEYS"]

RECORDED = ("body_accel", "deflection", "tyre_deflection", "road", "force", "force_desired", "tyre_load",
            "heave_accel", "pitch_accel", "roll_accel")
"""Signals every fused recording holds (it holds all the engine records for its inner loop)."""

# the kernels' (T,N,13,4) + (T,N,6) record and its copy in Results
_BYTES_PER_SAMPLE = 2 * 8 * (K.N_CS * 4 + K.N_BS)


def _as_list(value: Any) -> list[Any]:
    return list(value) if isinstance(value, (list, tuple)) else [value]


def simulate_fast(vehicle: VehicleParams | Sequence[VehicleParams], road: Road | Sequence[Road],
                  controller: PDCController | PassiveController | None | Sequence[Any] = None,
                  inner: HydraulicInnerLoop | IdealActuator | Sequence[Any] | None = None, *,
                  duration_s: float = 3.0, dt_s: float = 1e-3, block_steps: int | None = None, record: bool = True,
                  labels: Sequence[str] | None = None,
                  check_stability: bool = True) -> Results | dict[str, object]:
    """The closed loop of PDC-form ``controller`` and ``inner`` on a batch, fused and compiled.

    Parameters
    ----------
    vehicle, road : one for all scenarios or one per scenario, as :func:`suspension.simulation.engine.simulate`.
    controller : a :class:`PDCController` (PDC, H-inf, LQR), a :class:`PassiveController` or
        ``None`` (passive), or a list of them, one per scenario.
    inner : a :class:`HydraulicInnerLoop` or :class:`IdealActuator` (default ideal), or a list of
        them, one per scenario.
    duration_s, dt_s : simulated time and RK4 step (s).
    block_steps : steps per compiled call (roads are sampled per block); default
        :func:`~suspension.simulation.run.block_steps_for`: the whole run for a few scenarios, blocks
        of road samples of a few MB for many (each compiled call and road sampling costs some
        fixed time; the numbers do not depend on the blocks).
    record : return every signal the engine records; otherwise metrics on the fly.
    labels : one name per scenario.
    check_stability : refuse a ``dt_s`` above RK4's limit (:mod:`suspension.model.stability`).

    Returns
    -------
    Results or dict
        :class:`Results` (with ``failures``) when ``record``; otherwise ``{"x", "s", "metrics",
        "status"}``: final plant and inner-loop states (``inner.n_states`` columns for one inner
        loop, the kernels' 20 for a mixed batch; a diverged scenario's frozen at its last good
        step), per scenario the metrics (``None`` for a scenario that diverged) and ``"ok"`` or
        why it stopped. Memory independent of the number of steps.

    Raises
    ------
    ParameterError
        A bad batch (:func:`suspension.simulation.engine.validate_batch`) or a controller that
        is not PDC-form, before any work.

    Examples
    --------
    >>> from suspension import VehicleParams, preset
    >>> out = simulate_fast(VehicleParams(), preset("mild"), None, None, duration_s=0.05, record=False)
    >>> out["status"]
    ['ok']
    """
    ctrls = [c if c is not None else PassiveController() for c in _as_list(controller)]
    for i, c in enumerate(ctrls):
        if not isinstance(c, (PDCController, PassiveController)):
            raise ParameterError(f"controller[{i}] = {type(c).__name__}: the fused path takes a PDC-form controller"
                                 " (PDC, H-inf, LQR) or passive; run others with engine.simulate")
    inners = [il if il is not None else IdealActuator() for il in _as_list(inner)]
    for i, il in enumerate(inners):
        if not isinstance(il, (HydraulicInnerLoop, IdealActuator)):
            raise ParameterError(f"inner[{i}] = {type(il).__name__}: the fused path takes a HydraulicInnerLoop"
                                 " or an IdealActuator")
    batch = validate_batch(vehicle, road, inners[0] if len(inners) == 1 else inners, duration_s=duration_s,
                           dt_s=dt_s, labels=labels, block_steps=1 if block_steps is None else block_steps,
                           bytes_per_sample=_BYTES_PER_SAMPLE if record else 0, check_stability=check_stability)
    for name, seq in (("controller", ctrls), ("inner", inners)):
        if len(seq) not in (1, batch.n):
            raise ParameterError(f"{name}: {len(seq)} given for a batch of {batch.n}; give 1 or {batch.n}")
    out = simulate_fused(batch.car.params, batch.roads, ctrls if len(ctrls) > 1 else ctrls[0],
                         inners if len(inners) > 1 else inners[0], duration_s=duration_s, dt_s=dt_s,
                         block_steps=block_steps or block_steps_for(batch.n, batch.n_steps + 1), record=record,
                         labels=batch.labels, car=batch.car)
    caps = [None if isinstance(il, IdealActuator) else float(il.force_limit_n)
            for il in (inners * batch.n if len(inners) == 1 else inners)]
    failures = kernel_failures(out["fail_step"], out["bad"], dt_s, batch.car, caps)
    if not record:
        # one inner loop: its own state layout (inner.n_states columns); mixed: the kernels' 20
        s = out["s"][:, :inners[0].n_states].copy() if len(inners) == 1 else out["s"]
        return {"x": out["x"], "s": s,
                "metrics": [None if f is not None else m for f, m in zip(failures, out["metrics"], strict=True)],
                "status": ["ok" if f is None else str(f) for f in failures]}
    res: Results = out["results"]
    names = [getattr(c, "name", "passive") for c in ctrls]
    meta = {k: v for k, v in res.meta.items() if k not in ("fail_step", "fail_code")}
    meta.update({"controller": names[0] if len(names) == 1 else names,
                 "inner": inners[0].name if len(inners) == 1 else [il.name for il in inners],
                 "duration_s": duration_s, "engine": "numba", "corners": list(CORNERS)})
    return Results(res.time_s, res.signals, res.units, res.labels, meta=meta, failures=failures)


METRIC_KEYS = tuple(metric_table())
"""Every metric a run can have, in ``metrics.json``'s order (:func:`suspension.simulation.names.metric_table`;
a run has those of its inner loop, and a study table every one of its inner loops')."""
