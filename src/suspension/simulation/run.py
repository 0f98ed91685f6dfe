"""Python drivers of the kernels: what ``engine.simulate`` and ``fastpath.simulate_fast`` become.

:func:`simulate_stepped` runs any Python outer controller (one :func:`~.kernels.step_batch` per
step) and :func:`simulate_fused` a PDC-form controller inside :func:`~.kernels.run_fused`, a block
of steps per compiled call. Both take one vehicle, road, controller and inner loop per scenario
(or one for all), so a batch may mix them; both return per-scenario ``fail_step``/``fail_code``.
They do no validation beyond shapes (issue 9's shared batch validation goes in front of them).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from suspension import core as K
from suspension.actuators.records import actuator_record
from suspension.controllers.pdc import controller_record
from suspension.exceptions import ControllerOutputError, ParameterError, ParameterTypeError
from suspension.model.batch import CarBatch
from suspension.model.params import VehicleParams
from suspension.model.road import Road
from suspension.validation import check_array, check_number, check_whole_steps, short_repr

__all__ = ["Batch", "make_batch", "road_block", "road_groups", "sample_roads", "simulate_stepped", "simulate_fused",
           "block_steps_for", "ROAD_BLOCK_BYTES"]

#: What one block's road samples (displacement and velocity at three stage times, four corners,
#: float64) may take: the default block of :func:`block_steps_for`.
ROAD_BLOCK_BYTES = 8 * 2 ** 20


class Batch:
    """The records of a batch and the per-scenario lists they came from.

    ``car`` is the batch's :class:`~suspension.model.batch.CarBatch` when the caller has built it
    already (``engine.validate_batch`` does), so a vehicle's matrices are built once.
    """

    def __init__(self, vehicles: list[VehicleParams], roads: list[Road], inners: list[Any],
                 controllers: list[Any] | None, car: CarBatch | None = None) -> None:
        self.vehicles, self.roads, self.inners, self.controllers = vehicles, roads, inners, controllers
        self.n = len(vehicles)
        self.carbatch = car if car is not None and car.n == self.n else CarBatch(vehicles)
        self.car = self.carbatch.record
        self.act = actuator_record(inners)
        self.ctrl = controller_record(controllers) if controllers is not None else None
        self.wheelbase = self.carbatch.wheelbase
        self.road_groups: dict[tuple[int, float], list[int]] | None = None


def _per_scenario(name: str, value: Any, kind: type | tuple[type, ...] | None, n: int | None) -> list[Any]:
    items = [value] if (kind is not None and isinstance(value, kind)) or not isinstance(value, (list, tuple)) \
        else list(value)
    if n is not None and len(items) not in (1, n):
        raise ParameterError(f"{name}: {len(items)} given for a batch of {n}; give 1 or {n}")
    return items


def make_batch(vehicle: Any, road: Any, inner: Any, controller: Any = None, *, fused: bool = False,
               car: CarBatch | None = None) -> Batch:
    """One vehicle / road / inner loop (/ PDC controller when ``fused``) per scenario, or one for all
    (``car``: the vehicles' CarBatch, when built already)."""
    vehicles = _per_scenario("vehicle", vehicle, VehicleParams, None)
    roads = _per_scenario("road", road, Road, None)
    for name, seq, kind in (("vehicle", vehicles, VehicleParams), ("road", roads, Road)):
        for i, v in enumerate(seq):
            if not isinstance(v, kind):
                raise ParameterTypeError(f"{name}[{i}] = {short_repr(v)}: must be a {kind.__module__}.{kind.__name__}")
    # an inner loop is an engine object or an (ActuatorParams, ArcParams, law[, cap]) tuple
    spec = isinstance(inner, tuple) and len(inner) in (3, 4) and isinstance(inner[2], str)
    inners = [inner] if spec or not isinstance(inner, list | tuple) else list(inner)
    ctrls = _per_scenario("controller", controller, None, None) if fused else None
    n = max(len(vehicles), len(roads), len(inners), len(ctrls or [None]))
    for name, seq in (("vehicle", vehicles), ("road", roads), ("inner", inners), ("controller", ctrls or [None])):
        if len(seq) not in (1, n):
            raise ParameterError(f"{name}: {len(seq)} given for a batch of {n}; give 1 or {n}")
    ext = lambda seq: seq * n if len(seq) == 1 else seq  # noqa: E731
    return Batch(ext(vehicles), ext(roads), ext(inners), ext(ctrls) if fused else None, car)


def block_steps_for(n: int, total: int) -> int:
    """Steps per block for ``n`` scenarios of ``total`` samples: as many as keep a block's road
    samples within :data:`ROAD_BLOCK_BYTES` (the whole run for a few scenarios), at least 50.

    Parameters
    ----------
    n : int
        Scenarios.
    total : int
        Samples per scenario.

    Returns
    -------
    int

    Examples
    --------
    >>> block_steps_for(1, 2001), block_steps_for(10000, 2001)
    (2001, 50)
    """
    return int(min(total, max(50, ROAD_BLOCK_BYTES // (max(n, 1) * 2 * 3 * 4 * 8))))


def road_block(batch: Batch, t: np.ndarray, dt: float, velocity: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """Road displacement and velocity (len(t),3,N,4) at t, t + dt/2, t + dt for a batch (velocity
    None when not asked for): :func:`sample_roads` of its roads and wheelbases."""
    if batch.road_groups is None:  # the grouping is the same for every block
        batch.road_groups = road_groups(batch.roads, batch.wheelbase)
    return sample_roads(batch.roads, batch.wheelbase, t, dt, velocity, batch.road_groups)


def road_groups(roads: Sequence[Road], wheelbase: np.ndarray) -> dict[tuple[int, float], list[int]]:
    """The scenarios of each distinct (road, wheelbase), which see the same corner inputs."""
    groups: dict[tuple[int, float], list[int]] = {}
    for b, (road, wb) in enumerate(zip(roads, wheelbase, strict=True)):
        groups.setdefault((id(road), float(wb)), []).append(b)
    return groups


def sample_roads(roads: Sequence[Road], wheelbase: np.ndarray, t: np.ndarray, dt: float,
                 velocity: bool = True,
                 groups: dict[tuple[int, float], list[int]] | None = None) -> tuple[np.ndarray, np.ndarray | None]:
    """Road displacement and velocity (len(t),3,N,4) under each corner at t, t + dt/2, t + dt (an
    RK4 step's three road samples) of one road and wheelbase per scenario; one evaluation and one
    broadcast assignment per distinct (road, wheelbase) (``groups``: :func:`road_groups`, when
    known)."""
    t = check_array("t", t, ndim=1)
    dt = check_number("dt", dt, lo=0.0, unit="s", whole=True)
    for i, r in enumerate(roads):
        if not isinstance(r, Road):
            raise ParameterTypeError(f"roads[{i}] = {short_repr(r)}: must be a suspension.model.road.Road")
    wheelbase = check_array("wheelbase", wheelbase, shape=(len(roads),))
    grid = np.concatenate([t[:, None], t[:, None] + 0.5 * dt, t[:, None] + dt], axis=1).ravel()
    groups = groups if groups is not None else road_groups(roads, wheelbase)
    n = len(roads)
    disp = np.empty((grid.size, n, 4))
    vel = np.empty((grid.size, n, 4)) if velocity else None
    for (_, wb), idx in groups.items():
        d, v = roads[idx[0]].corner_inputs(grid, wb)
        sel = idx[0] if len(idx) == 1 else (slice(idx[0], idx[-1] + 1) if idx == list(range(idx[0], idx[-1] + 1))
                                            else np.array(idx))
        disp[:, sel] = d if len(idx) == 1 else d[:, None, :]
        if vel is not None:
            vel[:, sel] = v if len(idx) == 1 else v[:, None, :]
    shape = (t.size, 3, n, 4)
    return disp.reshape(shape), (vel.reshape(shape) if vel is not None else None)


def _buffers(batch: Batch, total: int, record: bool, channels: np.ndarray):
    if record:  # rows a failed scenario never reached are set to NaN in _finish
        return np.empty((total, batch.n, channels.size, 4)), np.empty((total, batch.n, K.N_BS))
    return np.empty((1, 1, channels.size, 4)), np.empty((1, 1, K.N_BS))


def _finish(batch: Batch, time: np.ndarray, dt: float, rec_c, rec_b, channels, record, acc, do_metrics,
            x, s, fail_step, fail_code, bad, labels, meta) -> dict[str, Any]:
    from suspension.simulation.metrics import metric_dicts
    from suspension.simulation.results import SIGNAL_UNITS, Results

    out: dict[str, Any] = {"x": x, "s": s, "fail_step": fail_step, "fail_code": fail_code, "bad": bad}
    if do_metrics:
        out["metrics"] = metric_dicts(acc, dt, batch.car.rattle_limit, batch.car.static_tyre_load,
                                        [K.signal_names(law) for law in batch.act.law])
    if record:
        for b in np.flatnonzero(fail_step >= 0):  # nothing was recorded from the failure on
            rec_c[fail_step[b]:, b] = np.nan
            rec_b[fail_step[b]:, b] = np.nan
        laws = set(batch.act.law.tolist())
        wanted = set().union(*(K.signal_names(law) for law in laws))  # as engine.simulate records
        column = {K.CORNER_SIGNALS[c]: q for q, c in enumerate(channels)}
        sig = {}
        for name in K.RECORD_ORDER:  # engine.simulate's order, so metrics come in one order
            if name in column and name in wanted:
                sig[name] = rec_c[:, :, column[name]].copy()
            elif name in K.BODY_SIGNALS:
                sig[name] = rec_b[:, :, K.BODY_SIGNALS.index(name)].copy()
        labels = list(labels) if labels is not None else [f"scenario{i}" for i in range(batch.n)]
        out["results"] = Results(time, sig, {k: SIGNAL_UNITS[k] for k in sig}, labels, meta={
            **meta, "dt_s": dt, "rattle_limit_m": batch.car.rattle_limit.tolist(),
            "static_tyre_load_n": batch.car.static_tyre_load.tolist(),
            "fail_step": fail_step.tolist(), "fail_code": fail_code.tolist()})
    return out


def simulate_stepped(vehicle: Any, road: Any, controller: Any, inner: Any, *, duration_s: float = 3.0,
                     dt_s: float = 1e-3, block_steps: int = 500, record: bool = True, metrics: bool = False,
                     labels: Sequence[str] | None = None, car: CarBatch | None = None,
                     on_block: Callable[[int, int], None] | None = None,
                     meta: dict[str, Any] | None = None, wk_sos: np.ndarray | None = None) -> dict[str, Any]:
    """A Python outer controller (``controllers.base.OuterController``) on the core, one
    :func:`~suspension.core.step_batch` per step.

    ``car`` is the vehicles' CarBatch when built already (it is what the controller is handed);
    ``on_block(done, total)`` is called after each block of samples; ``meta`` goes into the
    Results; ``wk_sos`` is the Wk filter at ``dt_s`` when designed already (``metrics.wk_sos``).
    Returns ``x``, ``s``, ``fail_step``, ``fail_code``, ``bad``, ``controller_failures`` (scenario ->
    why the controller's force stopped it: :func:`~suspension.controllers.base.nonfinite_force`),
    and ``results`` (when ``record``, signals as engine.simulate names them) and ``metrics``
    (streamed, when ``metrics``). The controller's forces are checked at every call
    (:func:`~suspension.controllers.base.check_forces`): a wrong shape or type is refused.
    """
    from suspension.controllers.base import Observation, check_forces, check_outer_controller, nonfinite_force
    from suspension.simulation.metrics import wk_sos as design_wk

    check_outer_controller(controller)
    batch = make_batch(vehicle, road, inner, car=car)
    n_steps = check_whole_steps(duration_s, dt_s, duration_name="duration_s", dt_name="dt_s")
    total = n_steps + 1
    carb = batch.carbatch  # what a Python controller is handed
    x, s = K.initial_state(batch.n)
    channels = np.arange(K.N_CS, dtype=np.int64)
    rec_c, rec_b = _buffers(batch, total, record, channels)
    sos = design_wk(dt_s) if wk_sos is None else np.ascontiguousarray(wk_sos, dtype=float)
    acc, wk, fail_step, fail_code, bad = _run_state(batch.n, metrics, sos)
    # the sample times block by block (the same numbers as dt * arange(total)): a run that
    # records nothing keeps nothing of its length
    time = dt_s * np.arange(total) if record else None
    u_prev = np.zeros((batch.n, 4))
    # a command signal of time that gives its rate (``rate(obs, car)``, e.g. analysis.SineForce)
    # is followed at each stage's time on the continuous command path; others are held and filtered
    rate = getattr(controller, "rate", None)
    # one that also gives both at many times at once (``command_signal(t)``) is a block of steps per
    # compiled call: its forces do not depend on the state
    block_signal = getattr(controller, "command_signal", None) if rate is not None else None
    signal = np.zeros((1, 3, 2, batch.n, 4))
    broken: dict[int, str] = {}  # scenario -> why its controller's force stopped it
    for b0 in range(0, total, block_steps):
        b1 = min(b0 + block_steps, total)
        tb = dt_s * np.arange(b0, b1)
        disp, vel = road_block(batch, tb, dt_s)
        if block_signal is not None:
            sig = _block_signal(controller, block_signal, tb, dt_s, batch.n)
            live = fail_step < 0
            K.step_batch(x, s, sig[:, 0, 0], disp, b0, b1 - b0, total, dt_s, batch.car, batch.act, record, rec_c,
                         rec_b, 0, channels, metrics, acc, wk, sos, fail_step, fail_code, bad, sig, True)
            # a scenario the kernel stopped on a non-finite force (not its state): say why
            for i in np.flatnonzero(live & (fail_step >= 0) & (bad[:, K.N_BAD - 1] == 1.0)):
                broken.setdefault(int(i), nonfinite_force(controller, sig[fail_step[i] - b0, 0, 0, i]))
            if on_block is not None:
                on_block(b1, total)
            continue
        for j, k in enumerate(range(b0, b1)):
            force_now = K.actuator_force_batch(s, u_prev, batch.act)
            obs = Observation(float(tb[j]), x, disp[j, 0], vel[j, 0], force_now)
            # a user's controller: checked before the compiled step reads it (shape, type, finite)
            u_des = check_forces(controller, controller(obs, carb), batch.n, finite=False)
            if rate is not None:  # the signal and its rate at the step's three stage times
                for q, tq in enumerate((tb[j], tb[j] + 0.5 * dt_s, tb[j] + dt_s)):
                    oq = obs if q == 0 else Observation(float(tq), x, disp[j, 0], vel[j, 0], force_now)
                    signal[0, q, 0] = u_des if q == 0 else check_forces(controller, controller(oq, carb), batch.n,
                                                                        finite=False)
                    signal[0, q, 1] = check_forces(controller, rate(oq, carb), batch.n, "rate returned",
                                                   finite=False)
            if not np.isfinite(u_des).all():  # the kernel stops these scenarios at this sample; note why
                for i in np.flatnonzero(~np.isfinite(u_des).all(axis=1)):
                    if fail_step[i] < 0:
                        broken.setdefault(int(i), nonfinite_force(controller, u_des[i]))
            K.step_batch(x, s, u_des[None], disp[j:j + 1], k, 1, total, dt_s, batch.car, batch.act,
                         record, rec_c, rec_b, 0, channels, metrics, acc, wk, sos, fail_step, fail_code, bad, signal,
                         rate is not None)
            # a stopped scenario's state is frozen and its command never used: keep both finite
            u_prev = u_des if fail_step.max() < 0 else np.where(fail_step[:, None] < 0, u_des, 0.0)
        if on_block is not None:
            on_block(b1, total)
    meta = meta if meta is not None else {"controller": getattr(controller, "name", type(controller).__name__),
                                          "engine": "kernels-stepped"}
    out = _finish(batch, time, dt_s, rec_c, rec_b, channels, record, acc, metrics, x, s, fail_step, fail_code,
                  bad, labels, meta)
    out["controller_failures"] = broken
    return out


def _block_signal(controller: Any, command_signal: Callable, tb: np.ndarray, dt: float, n: int) -> np.ndarray:
    """A command signal's force and rate (len(tb),3,2,N,4) at t, t + dt/2, t + dt of each step starting
    at ``tb`` (the times the one-step path evaluates it at), from ``command_signal(t)``: checked as
    every controller output is (shape, real; a non-finite force stops its scenario in the kernel)."""
    from suspension.controllers.base import check_forces

    t = np.stack([tb, tb + 0.5 * dt, tb + dt], axis=1).ravel()
    f, r = command_signal(t)
    m = t.size
    sig = np.empty((tb.size, 3, 2, n, 4))
    for q, (what, v) in enumerate((("force", f), ("rate", r))):
        if np.shape(v) != (m, n, 4):
            name = getattr(controller, "name", type(controller).__name__)
            raise ControllerOutputError(f"controller {name!r}: command_signal's {what} has shape {np.shape(v)}; must"
                                        f" be ({m}, {n}, 4) for {m} times, {n} scenarios, 4 corners")
        v = check_forces(controller, np.reshape(v, (m * n, 4)), m * n, f"command_signal {what}", finite=False)
        sig[:, :, q] = v.reshape(tb.size, 3, n, 4)
    return sig


def _run_state(n: int, metrics: bool, sos: np.ndarray) -> tuple[np.ndarray, ...]:
    """The per-scenario buffers both drivers carry: metric accumulators (and the Wk filter states),
    the failing step (-1: ok) and code, and the state a failing scenario reached."""
    acc, wk = K.new_accumulators(n if metrics else 1, sos)
    return acc, wk, np.full(n, -1, dtype=np.int64), np.zeros(n, dtype=np.int64), K.new_bad(n)


def simulate_fused(vehicle: Any, road: Any, controller: Any, inner: Any, *, duration_s: float = 3.0,
                   dt_s: float = 1e-3, block_steps: int = 500, record: bool = True, metrics: bool | None = None,
                   channels: Sequence[str] | None = None, labels: Sequence[str] | None = None,
                   car: CarBatch | None = None, wk_sos: np.ndarray | None = None,
                   on_block: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """PDC-form controllers (PDC, H-inf, LQR, ``None`` = passive; one per scenario or one for all)
    inside :func:`~.kernels.run_fused`, ``block_steps`` samples per compiled call.

    ``metrics`` defaults to ``not record`` (streaming); ``channels`` picks the recorded corner
    signals (default all); ``car`` the vehicles' CarBatch and ``wk_sos`` the Wk filter at
    ``dt_s`` when built already; ``on_block(done, total)`` is called after each block. Returns as
    :func:`simulate_stepped`.
    """
    from suspension.simulation.metrics import wk_sos as design_wk

    batch = make_batch(vehicle, road, inner, controller, fused=True, car=car)
    metrics = (not record) if metrics is None else metrics
    n_steps = check_whole_steps(duration_s, dt_s, duration_name="duration_s", dt_name="dt_s")
    total = n_steps + 1
    x, s = K.initial_state(batch.n)
    names = K.CORNER_SIGNALS if channels is None else tuple(channels)
    unknown = [c for c in names if c not in K.CORNER_SIGNALS]
    if unknown or isinstance(channels, str):
        raise ParameterError(f"channels = {short_repr(channels)}: a list of corner signals, each of"
                             f" {', '.join(K.CORNER_SIGNALS)}")
    ch = np.array([K.CORNER_SIGNALS.index(c) for c in names], dtype=np.int64)
    rec_c, rec_b = _buffers(batch, total, record, ch)
    sos = design_wk(dt_s) if wk_sos is None else np.ascontiguousarray(wk_sos, dtype=float)
    acc, wk, fail_step, fail_code, bad = _run_state(batch.n, metrics, sos)
    time = dt_s * np.arange(total) if record else None  # block by block otherwise (see simulate_stepped)
    # the road's velocity enters only a continuous outer law (its derivative)
    continuous = bool(batch.act.continuous.any())
    no_vel = np.zeros((1, 3, batch.n, 4))
    run = K.fused_driver(batch.n)  # one scenario: the serial driver (the parallel one is not compiled)
    for b0 in range(0, total, block_steps):
        b1 = min(b0 + block_steps, total)
        disp, vel = road_block(batch, dt_s * np.arange(b0, b1), dt_s, velocity=continuous)
        run(x, s, b0, b1 - b0, total, dt_s, disp, vel if vel is not None else no_vel, batch.car, batch.act,
            batch.ctrl, record, rec_c, rec_b, 0, ch, metrics, acc, wk, sos, fail_step, fail_code, bad)
        if on_block is not None:
            on_block(b1, total)
    meta = {"controller": [getattr(c, "name", "passive") for c in batch.controllers], "engine": "kernels-fused"}
    return _finish(batch, time, dt_s, rec_c, rec_b, ch, record, acc, metrics, x, s, fail_step, fail_code, bad,
                   labels, meta)
