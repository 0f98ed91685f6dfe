"""Fixed-step RK4 integration of plant + inner loops + outer controller, a batch at once.

The state of scenario ``k`` is ``[x (14), s (inner-loop states)]``. At each step the outer
controller (any Python object of the :class:`OuterController` protocol) sees ``x`` and the road
under each corner and returns four desired corner forces, held constant over the step
(zero-order hold). For the shipped inner loops (:class:`IdealActuator`, :class:`HydraulicInnerLoop`)
all the physics of the step (plant, inner loop, RK4, projection, divergence check, recording) is
one compiled :func:`suspension.core.step_batch` call over the batch, the models
written once in :mod:`suspension.core`. An inner loop of the user's own runs on a
numpy RK4 loop here (it has no compiled twin).

Before any work, :func:`validate_batch` (shared with :func:`suspension.simulation.fastpath.simulate_fast`)
checks the batch: counts, time step and duration, step count, the memory of the recorded signals,
each road's coverage of the run and RK4's step limit (:mod:`suspension.model.stability`).

After every step a scenario whose state is non-finite or beyond :func:`divergence_bounds` is
stopped: its state is frozen at the last good step (so nothing non-finite enters the batch's
arithmetic), its samples from then on are NaN, and :attr:`Results.failures` says when and why.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from suspension import core as K
from suspension.actuators.base import IdealActuator, InnerLoop, actuator_row
from suspension.actuators.hydraulic import HydraulicInnerLoop
from suspension.controllers.base import (
    Observation,
    OuterController,
    PassiveController,
    check_forces,
    check_outer_controller,
    nonfinite_force,
)
from suspension.controllers.pdc import PDCController
from suspension.exceptions import ControllerOutputError, ParameterError, ParameterTypeError
from suspension.model.batch import CarBatch
from suspension.model.params import CORNERS, ActuatorParams, ArcParams, VehicleParams
from suspension.model.road import Road
from suspension.model.stability import check_step
from suspension.simulation.results import SIGNAL_UNITS, Failure, Results
from suspension.simulation.run import sample_roads, simulate_fused, simulate_stepped
from suspension.validation import (
    check_array,
    check_callable,
    check_number,
    check_type,
    check_whole_steps,
    short_repr,
)

__all__ = ["command_path",
           "simulate", "Batch", "validate_batch", "divergence_bounds", "kernel_failures", "MAX_STEPS",
           "MEMORY_FRACTION", "kernel_path", "kernels_cached", "FIRST_COMPILE_TEXT"]

#: What a first run's compile of the kernels costs (measured: 25 CPU s for a passive run through the ideal
#: actuator, 9 more for the stepped driver of backstepping + ARC, ``NUMBA_CACHE_DIR`` empty), for a progress line.
FIRST_COMPILE_TEXT = "first run only: about 30 s of CPU, minutes on a busy machine"

MAX_STEPS = 10 ** 8  # steps per scenario: 28 h simulated at 1 ms, hours of wall time per scenario
MEMORY_FRACTION = 0.8  # recorded signals may use this share of the memory available at the start














def _check_time(dt: float, duration: float) -> int:
    """The steps of a run: finite numbers > 0, ``dt <= duration``, and a whole number of steps (a
    run ends at the duration asked, never a fraction of a step past it)."""
    check_number("dt", dt, lo=0.0, unit="s", whole=True)
    return check_whole_steps(duration, dt)


def divergence_bounds() -> dict[str, float]:
    """The bounds beyond which a state counts as exploded (besides any non-finite value).

    ``deflection_m`` and ``tyre_deflection_m`` (relative motions, so a road climbing a hill is no
    divergence), ``angle_rad`` (pitch, roll: the corner map is a small-angle one, at 1.5 rad the
    car is on its side) and ``force_factor`` (the filtered force command of a hydraulic inner loop,
    in multiples of its force cap). These are the compiled kernels' bounds
    (:data:`suspension.core.MAX_STROKE_M` ...), so both engines stop a scenario at
    the same step. Each is far beyond what the car can do, so only a run that has left physics
    trips it; RK4 past its stability limit grows ~2.5x a step and gets there in a few dozen steps.

    Returns
    -------
    dict of str to float

    Examples
    --------
    >>> divergence_bounds()["angle_rad"]
    1.5
    """
    return {"deflection_m": K.MAX_STROKE_M, "tyre_deflection_m": K.MAX_STROKE_M, "angle_rad": K.MAX_ANGLE_RAD,
            "force_factor": K.MAX_FORCE_FACTOR}


def _divergence_record(n: int, cap: float | None) -> K.ActuatorRecord:
    """The ActuatorRecord :func:`_state_ok` checks with: an ideal law (no force-command bound) or a
    hydraulic one whose cap bounds ``s[:, 4:8]`` (built once per run, not per step)."""
    law, cap_n = (K.LAW_IDEAL, np.inf) if cap is None else (K.LAW_ARC, float(cap))
    row = actuator_row(ActuatorParams(), ArcParams(), law, cap_n, 0.0, False)
    return K.stack_records(K.ActuatorRecord, [row] * n, K.ACTUATOR_DTYPES)


def _state_ok(x: np.ndarray, s: np.ndarray, car: CarBatch, y0: np.ndarray, act: K.ActuatorRecord) -> np.ndarray:
    """(N,) True where plant state ``x`` (N,14) and inner state ``s`` pass the core's
    :func:`~suspension.core.state_code` with ``act`` (:func:`_divergence_record`) and ``s`` is finite."""
    n = x.shape[0]
    full = np.zeros((n, K.N_INNER))
    m = min(s.shape[1], K.N_INNER)
    full[:, :m] = s[:, :m]
    code = K.state_code_batch(np.ascontiguousarray(x, dtype=float), full, np.ascontiguousarray(y0, dtype=float),
                              car.record, act)
    return (code == K.FAIL_OK) & np.isfinite(s).all(axis=1)


_RATES = ("heave rate", "pitch rate", "roll rate", *(f"wheel rate {c}" for c in CORNERS))


def _reason(x: np.ndarray, s: np.ndarray, T: np.ndarray, y0: np.ndarray, cap: float | None = None) -> str:
    """Why one scenario's state (x (14,), s, T (4,3), y0 (4,)) failed :func:`_state_ok`, in the
    order the kernels' ``state_code`` tests it."""
    b = divergence_bounds()
    checks = [(f"deflection {c}", T[i] @ x[0:3] - x[3 + i]) for i, c in enumerate(CORNERS)]
    checks += [(f"tyre deflection {c}", x[3 + i] - y0[i]) for i, c in enumerate(CORNERS)]
    checks += [("pitch", x[1]), ("roll", x[2])]
    checks += [(name, x[7 + k]) for k, name in enumerate(_RATES)]
    bad = [name for name, v in checks if not np.isfinite(v)] + [
        f"inner-loop state {k}" for k in np.flatnonzero(~np.isfinite(s))]
    if bad or not np.isfinite(x[0]):
        bad = bad or ["heave"]
        return f"non-finite state ({bad[0]}" + (f" and {len(bad) - 1} more)" if len(bad) > 1 else ")")
    bounds = [("pitch", x[1], b["angle_rad"], "rad"), ("roll", x[2], b["angle_rad"], "rad")]
    for i, c in enumerate(CORNERS):
        bounds += [(f"deflection {c}", T[i] @ x[0:3] - x[3 + i], b["deflection_m"], "m"),
                   (f"tyre deflection {c}", x[3 + i] - y0[i], b["tyre_deflection_m"], "m")]
        if cap is not None:
            bounds.append((f"filtered force command {c}", s[4 + i], b["force_factor"] * cap, "N"))
    for name, v, lim, unit in bounds:
        if abs(v) > lim:
            return f"|{name}| = {abs(v):.3g} {unit}, beyond the divergence bound {lim:g} {unit}"
    return "state beyond the divergence bounds"  # pragma: no cover - _state_ok and this agree


def kernel_failures(fail_step: np.ndarray, bad: np.ndarray, dt_s: float, car: CarBatch,
                    caps: Sequence[float | None]) -> list[Failure | None]:
    """The :class:`Failure` of each scenario from the kernels' ``fail_step`` and ``bad`` buffer.

    A failure is dated at the first sample whose state is not finite or out of bounds, as the
    numpy engine dates it: a non-finite input (desired force or road) at sample ``k`` stops the
    kernel there, and the state it leads to, at ``k + 1``, is what the message describes.

    Parameters
    ----------
    fail_step : (N,) int, -1 for a healthy scenario.
    bad : (N, kernels.N_BAD) the kernels' record of what a failing scenario reached.
    dt_s : the step (s).
    car : the batch's vehicles (corner maps).
    caps : per scenario, the force cap of a hydraulic inner loop, or ``None`` for an ideal one.

    Returns
    -------
    list of Failure or None

    Raises
    ------
    ParameterError
        A bad ``dt_s``, ``car`` not a CarBatch, arrays of the wrong shape or ``caps`` of another length.
    """
    dt_s = check_number("dt_s", dt_s, lo=0.0, unit="s", whole=True)
    check_type("car", car, CarBatch)
    fail_step = check_array("fail_step", fail_step, ndim=1).astype(np.int64)
    bad = check_array("bad", bad, shape=(fail_step.size, None), finite=False)
    if len(caps) != fail_step.size:
        raise ParameterError(f"caps: {len(caps)} given for {fail_step.size} scenario(s); give one per scenario")
    out: list[Failure | None] = []
    n_x, n_s = K.N_PLANT, K.N_INNER
    for b, k in enumerate(np.asarray(fail_step).tolist()):
        if k < 0:
            out.append(None)
            continue
        row = bad[b]
        when = k + 1 if row[-1] == 1.0 else k
        out.append(Failure(float(when * dt_s), _reason(row[:n_x], row[n_x:n_x + n_s], car.T[b],
                                                       row[n_x + n_s:n_x + n_s + 4], caps[b])))
    return out


@dataclass(frozen=True)
class Batch:
    """A validated batch: one vehicle (as :class:`CarBatch`), road and label per scenario, and
    the number of RK4 steps (``n_steps + 1`` samples from t = 0).

    Made by :func:`validate_batch`, which expands "one for all" to one per scenario.

    Attributes
    ----------
    car : CarBatch
        The vehicles, one per scenario (``car.n == n``), with their matrices built.
    roads : list of Road
        One road per scenario (the same object repeated when one was given for all).
    labels : list of str
        One name per scenario.
    n : int
        The number of scenarios.
    n_steps : int
        RK4 steps per scenario, ``round(duration_s / dt_s)``.
    """

    car: CarBatch
    roads: list[Road]
    labels: list[str]
    n: int
    n_steps: int


def _items(name: str, value: object, kind: type) -> list:
    """One ``kind`` for all scenarios, or a list of them: anything else refused naming ``name``."""
    if isinstance(value, kind):
        return [value]
    if isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            if not isinstance(v, kind):
                raise ParameterTypeError(f"{name}[{i}] = {short_repr(v)}: must be a {kind.__module__}.{kind.__name__}")
        return list(value)
    raise ParameterTypeError(f"{name} = {short_repr(value)}: must be a {kind.__module__}.{kind.__name__} or a list of"
                             " them (one per scenario)")


def _available_memory_bytes() -> int | None:
    """Memory available to a new allocation now: MemAvailable (Linux), else free pages."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def _bytes(b: float) -> str:
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if b >= scale:
            return f"{b / scale:.3g} {unit}"
    return f"{b:.0f} B"


def validate_batch(vehicle: VehicleParams | Sequence[VehicleParams], road: Road | Sequence[Road],
                   inner: object | None = None, *, duration_s: float, dt_s: float,
                   labels: Sequence[str] | None = None, block_steps: int = 1,
                   bytes_per_sample: int = 0, check_stability: bool = True,
                   memory_limit_bytes: int | None = None) -> Batch:
    """Check a batch before any work, as both engines do, and return it expanded.

    In this order, each refusal one :class:`ParameterError` naming the field, the value and what
    is allowed: every vehicle is a :class:`VehicleParams` and every road a :class:`Road`; 1 or N
    of each (N the batch size); ``labels`` (if given) one per scenario; ``block_steps`` a whole
    number >= 1; ``dt_s`` and ``duration_s`` finite, > 0, ``dt_s <= duration_s``; the recorded
    signals (``bytes_per_sample`` per scenario and sample, the engine's figure) within
    :data:`MEMORY_FRACTION` of the memory available now (or ``memory_limit_bytes``); at most
    :data:`MAX_STEPS` steps; ``road.check_run(duration_s, dt_s, wheelbase)`` for every scenario;
    and, if ``check_stability``, ``dt_s`` within RK4's stability limit for the fastest mode of
    plant and ``inner`` (:func:`suspension.model.stability.check_step`).

    Parameters
    ----------
    vehicle, road : one for all scenarios, or one per scenario.
    inner : the inner loop (its RK4 modes count in the stability check), a list of them (one per
        scenario), or ``None``.
    duration_s, dt_s : simulated time and RK4 step (s).
    labels : one per scenario; default ``scenario0`` ...
    block_steps : the engine's steps per block.
    bytes_per_sample : memory the engine records per scenario and sample (0: nothing recorded).
    check_stability : apply RK4's step limit (``False`` only to study the limit itself).
    memory_limit_bytes : the memory limit; default :data:`MEMORY_FRACTION` of what is available.

    Returns
    -------
    Batch
        Every per-scenario list expanded to the batch size.

    Raises
    ------
    ParameterError
        The first of the refusals above, before any work; for a batch of several scenarios a
        road's refusal names the scenario (``scenario 3 (label): ...``).

    Examples
    --------
    >>> from suspension import VehicleParams, preset
    >>> b = validate_batch(VehicleParams(), [preset("mild"), preset("malevolent")], duration_s=1.0, dt_s=1e-3)
    >>> b.n, b.n_steps, b.labels
    (2, 1000, ['scenario0', 'scenario1'])
    >>> validate_batch(VehicleParams(), preset("mild"), duration_s=1.0, dt_s=2.0)
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: dt = 2.0: must not exceed duration = 1.0
    """
    roads = _items("road", road, Road)
    vehicles = _items("vehicle", vehicle, VehicleParams)
    nv, nr = len(vehicles), len(roads)
    if nv == 0 or nr == 0 or (nv != nr and 1 not in (nv, nr)):
        raise ParameterError(f"{nr} road(s) for {nv} vehicle(s): give 1 or N of each (N scenarios),"
                             " e.g. one road for all vehicles or one road per vehicle")
    n = max(nv, nr)
    if labels is not None:
        if isinstance(labels, (str, bytes)) or not isinstance(labels, Sequence):
            raise ParameterTypeError(f"labels = {short_repr(labels)}: must be a list of names, one per scenario")
        labels = [str(x) for x in labels]
        if len(labels) != n:
            raise ParameterError(f"labels: {len(labels)} given for {n} scenario(s); give one per scenario")
    if isinstance(block_steps, bool) or not isinstance(block_steps, (int, np.integer)) or block_steps < 1:
        raise ParameterError(f"block_steps = {block_steps!r}: must be a whole number >= 1")
    n_steps = _check_time(dt_s, duration_s)
    if memory_limit_bytes is not None:
        check_number("memory_limit_bytes", memory_limit_bytes, lo=0.0, whole=True)
    bytes_per_sample = int(check_number("bytes_per_sample", bytes_per_sample, lo=0.0, strict=False, integer=True,
                                        whole=True))
    need = float(n_steps + 1) * (n * bytes_per_sample + 8)  # + the time axis
    if bytes_per_sample:
        if memory_limit_bytes is None:
            avail = _available_memory_bytes()
            limit = MEMORY_FRACTION * avail if avail is not None else 4e9
            source = (f"{MEMORY_FRACTION:.0%} of the {_bytes(avail)} available" if avail is not None
                      else "a fixed 4 GB (available memory unknown)")
        else:
            limit = check_number("memory_limit_bytes", memory_limit_bytes, lo=0.0, whole=True)
            source = "the limit given"
        if need > limit:
            raise ParameterError(
                f"duration = {duration_s!r} s at dt = {dt_s!r} s: recording {n_steps + 1:.3g} samples of {n}"
                f" scenario(s) needs {_bytes(need)}, above {_bytes(limit)} ({source}); shorten duration_s,"
                " raise dt_s or run fewer scenarios at once (a sweep records nothing)")
    if n_steps > MAX_STEPS:
        raise ParameterError(f"duration = {duration_s!r} s at dt = {dt_s!r} s: {n_steps:.3g} steps per scenario,"
                             f" above the limit of {MAX_STEPS:.0e}; shorten duration_s or raise dt_s")
    roads = roads * n if nr == 1 else roads
    vehicles = vehicles * n if nv == 1 else vehicles
    labels = labels if labels is not None else [f"scenario{i}" for i in range(n)]
    seen: set[tuple[int, float]] = set()
    for i, (r, v) in enumerate(zip(roads, vehicles, strict=True)):
        key = (id(r), v.a_m + v.b_m)
        if key in seen:
            continue
        seen.add(key)
        try:
            r.check_run(duration_s, dt_s, v.a_m + v.b_m)
        except ParameterError as exc:
            if n == 1:
                raise
            raise ParameterError(f"scenario {i} ({labels[i]}): {exc}") from None
    car = CarBatch(vehicles)
    if check_stability:
        # one inner loop for all, or one per scenario (the fused path): each distinct one is checked
        inners = list(inner) if isinstance(inner, (list, tuple)) else [inner]
        for one in {id(il): il for il in inners}.values():
            check_step(dt_s, car, one)
    return Batch(car, roads, labels, n, n_steps)


def _inner_array(inner: object, method: str, value: object, shape: tuple[int, ...]) -> np.ndarray:
    """What an inner loop of the user's own returned from ``method``, refused unless a real array of
    ``shape`` (the numpy engine would broadcast a wrong one silently)."""
    arr = value if isinstance(value, np.ndarray) else np.asarray(value)
    if arr.shape != shape or arr.dtype.kind not in "fiu":
        raise ControllerOutputError(
            f"inner loop {getattr(inner, 'name', type(inner).__name__)!r} ({type(inner).__name__}).{method} returned"
            f" {'an array of shape ' + str(arr.shape) if arr.dtype.kind in 'fiu' else short_repr(value)};"
            f" must be real numbers of shape {shape}")
    return arr.astype(float, copy=False)


def _engine_bytes_per_sample(inner: InnerLoop) -> int:
    """What :func:`simulate` records per scenario and sample: 10 corner and 6 body signals and
    the inner loop's own."""
    if type(inner) in (HydraulicInnerLoop, IdealActuator):  # the kernels' names (calling signals compiles them)
        law = K.LAWS[inner.law] if isinstance(inner, HydraulicInnerLoop) else K.LAW_IDEAL
        own = 4 * sum(name in ("spool", "force_filtered", "theta_hat") for name in K.signal_names(law))
        return 8 * (10 * 4 + 6 + own)
    s0 = inner.initial_state(1)
    z = np.zeros((1, 4))
    extra = inner.signals(s0, z, z, z)
    return 8 * (10 * 4 + 6 + sum(int(np.prod(np.shape(v)[1:])) for v in extra.values()))


def command_path(inner: object, fused: bool) -> str:
    """How the outer loop's force reaches ``inner`` on a run: ``"continuous"`` (a state-feedback
    law evaluated at every stage, inside the compiled loop, when the inner loop asks for it) or
    ``"sampled"`` (the force of each sample held over the step, through the command filter of a
    hydraulic loop).

    Parameters
    ----------
    inner : object
        The inner loop; its ``command_path`` (or its ``actuator.command_path``, for a
        :class:`HydraulicInnerLoop`) is ``"continuous"`` or ``"filtered"``; an object with neither
        counts as ``"filtered"``.
    fused : bool
        Whether the outer law runs inside the compiled loop (a PDC-form or passive controller on
        a shipped inner loop), the only place it can be evaluated at every stage.

    Returns
    -------
    str
        ``"continuous"`` or ``"sampled"``, as :attr:`Results.meta` records it.

    Raises
    ------
    ParameterTypeError
        ``fused`` is not a bool.

    Examples
    --------
    >>> command_path(IdealActuator(), fused=True), command_path(IdealActuator(), fused=False)
    ('continuous', 'sampled')
    """
    if not isinstance(fused, bool):
        raise ParameterTypeError(f"fused = {short_repr(fused)}: must be True or False")
    own = getattr(getattr(inner, "actuator", None), "command_path", None) or getattr(inner, "command_path", None)
    return "continuous" if fused and own == "continuous" else "sampled"


def _meta(controller: object, inner: object, dt_s: float, duration_s: float, car: CarBatch,
          engine: str) -> dict:
    """What a Results records about how it was made (both engine paths)."""
    return {"controller": getattr(controller, "name", type(controller).__name__), "inner": inner.name,
            "dt_s": dt_s, "duration_s": duration_s, "rattle_limit_m": car.limit[:, 0].tolist(),
            "static_tyre_load_n": car.static_tyre.tolist(), "engine": engine,
            "command_path": command_path(inner, engine == "kernels-fused")}


_INNER_METHODS = ("initial_state", "force", "derivative", "signals")


def _check_inner(inner: object) -> InnerLoop:
    """The inner loop of a run: ``None`` is the ideal actuator (the documented default), anything
    else must be an InnerLoop (a ``name``, ``n_states`` and its methods)."""
    if inner is None:
        return IdealActuator()
    missing = [m for m in _INNER_METHODS if not callable(getattr(inner, m, None))]
    if missing or not isinstance(getattr(inner, "name", None), str) or \
            not isinstance(getattr(inner, "n_states", None), (int, np.integer)):
        raise ParameterTypeError(
            f"inner = {short_repr(inner)}: must be an inner loop (suspension.actuators.base.InnerLoop: a name,"
            f" n_states and {', '.join(_INNER_METHODS)}), e.g. suspension.registry.make_inner('arc', cfg), or None"
            " for the ideal actuator")
    return inner  # type: ignore[return-value]


def simulate(vehicle: VehicleParams | Sequence[VehicleParams],
             road: Road | Sequence[Road],
             controller: OuterController | str = "passive",
             inner: InnerLoop | None = None,
             *, duration_s: float = 3.0, dt_s: float = 1e-3,
             labels: Sequence[str] | None = None,
             block_steps: int = 500,
             on_block: Callable[[int, int], None] | None = None,
             check_stability: bool = True) -> Results:
    """Simulate a batch of scenarios and return every named signal.

    Parameters
    ----------
    vehicle : VehicleParams or sequence of them
        One set for all scenarios, or one per scenario.
    road : Road or sequence of Road
        One road for all, or one per scenario (1 or N of each).
    controller : outer controller, or ``"passive"`` (the default: :class:`PassiveController`); ``None``
        is refused. A controller written in Python is sampled once per step and its forces checked
        each time (:func:`~suspension.controllers.base.check_forces`: exactly (N, 4), real, finite).
    inner : inner loop; default (``None``) :class:`IdealActuator`.
    duration_s, dt_s : simulated time and RK4 step (s).
    labels : one name per scenario.
    block_steps : steps per block of road sampling (and per ``on_block`` call).
    on_block : called with (samples done, samples in all) after each block.
    check_stability : refuse a ``dt_s`` above RK4's limit (:mod:`suspension.model.stability`).

    Returns
    -------
    Results
        With :attr:`Results.failures` for scenarios that diverged (their samples NaN from the
        failure on); :meth:`Results.check` raises for them.

    Raises
    ------
    ParameterError
        A bad batch (:func:`validate_batch`) or argument (``ParameterTypeError``: a Config where a
        VehicleParams is expected, ``None`` as the controller), before any work.
    ControllerOutputError
        A Python controller returned forces of another shape than (N, 4), not real, or not finite.

    Examples
    --------
    >>> from suspension import VehicleParams, preset
    >>> res = simulate(VehicleParams(), preset("mild"), duration_s=0.5)
    >>> res.signals["deflection"].shape, res.meta["engine"], res.failures
    ((501, 1, 4), 'kernels-fused', [None])
    """
    if isinstance(controller, str):
        if controller != "passive":
            raise ParameterError(f"controller = {controller!r}: the one name simulate takes is 'passive'; make"
                                 " another with suspension.registry.make_controller(name, cfg)")
        controller = PassiveController()
    check_outer_controller(controller)
    inner = _check_inner(inner)
    if on_block is not None:
        check_callable("on_block", on_block, "a callable (samples done, samples in all)")
    if not isinstance(check_stability, bool):
        raise ParameterTypeError(f"check_stability = {short_repr(check_stability)}: must be True or False")
    batch = validate_batch(vehicle, road, inner, duration_s=duration_s, dt_s=dt_s, labels=labels,
                           block_steps=block_steps, bytes_per_sample=_engine_bytes_per_sample(inner),
                           check_stability=check_stability)
    if type(inner) in (HydraulicInnerLoop, IdealActuator):
        if isinstance(controller, (PDCController, PassiveController)):
            # a state-feedback law runs inside the compiled loop, where the inner loop can follow it
            # in continuous time (ActuatorParams.command_path)
            return _simulate_fused(batch, controller, inner, dt_s, duration_s, block_steps, on_block)
        return _simulate_kernels(batch, controller, inner, dt_s, duration_s, block_steps, on_block)
    # An inner loop of the user's own (any object of the InnerLoop protocol, or a subclass that
    # overrides its Python methods) has no compiled twin: it runs on this numpy RK4 loop, which
    # therefore stays. tests/test_kernels.py holds it equal to the kernels for the shipped loops.
    n, n_steps, car = batch.n, batch.n_steps, batch.car
    ideal = inner.n_states == 0
    limit = getattr(inner, "force_limit_n", np.inf)
    cap = None if ideal else float(limit)
    div_act = _divergence_record(n, cap)

    x = np.zeros((n, 14))
    s = _inner_array(inner, "initial_state", inner.initial_state(n), (n, int(inner.n_states)))
    project = getattr(inner, "project", None)  # e.g. keep an adapted parameter in its bounds
    rec: dict[str, np.ndarray] = {}
    alive = np.ones(n, dtype=bool)
    fail_sample = np.full(n, n_steps + 1)  # index of the first bad sample, per scenario
    failures: list[Failure | None] = [None] * n

    def rhs(x: np.ndarray, s: np.ndarray, u_des: np.ndarray, y0: np.ndarray):
        u = np.clip(u_des, -limit, limit) if ideal else _inner_array(inner, "force", inner.force(s), (n, 4))
        f = car.forces(x, u, y0)
        dx = np.concatenate([x[:, 7:14], f["qbdd"], f["zudd"]], axis=1)
        if ideal:
            return dx, s, f, u
        rel_acc = f["ysdd"] - f["zudd"]
        ds = _inner_array(inner, "derivative", inner.derivative(s, u_des, f["deflection_rate"], rel_acc), s.shape)
        return dx, ds, f, u

    time = dt_s * np.arange(n_steps + 1)
    u_prev = np.zeros((n, 4))
    for b0 in range(0, n_steps + 1, block_steps):
        b1 = min(b0 + block_steps, n_steps + 1)
        disp, vel = sample_roads(batch.roads, car.wheelbase, time[b0:b1], dt_s)
        for j, k in enumerate(range(b0, b1)):
            y0, y0h, y01 = disp[j, 0], disp[j, 1], disp[j, 2]
            force_now = (np.clip(u_prev, -limit, limit) if ideal
                         else _inner_array(inner, "force", inner.force(s), (n, 4)))
            obs = Observation(float(time[k]), x, y0, vel[j, 0], force_now)
            u_des = check_forces(controller, controller(obs, car), n, finite=False)
            broken = alive & ~np.isfinite(u_des).all(axis=1)
            for i in np.flatnonzero(broken):  # its scenario stops, dated as the kernels date it; the others run on
                failures[i] = Failure(float(time[min(k + 1, n_steps)]), nonfinite_force(controller, u_des[i]))
                fail_sample[i] = min(k + 1, n_steps)
            alive &= ~broken
            if not alive.all():  # a stopped scenario's command is never used: keep it finite
                u_des = np.where(alive[:, None], u_des, 0.0)
            k1x, k1s, f, u = rhs(x, s, u_des, y0)
            _record(rec, k, n_steps + 1, f, u, u_des, y0, x,
                    inner.signals(s, u_des, f["deflection_rate"], f["ysdd"] - f["zudd"]))
            if k == n_steps:
                break
            h = dt_s
            k2x, k2s, _, _ = rhs(x + 0.5 * h * k1x, s + 0.5 * h * k1s, u_des, y0h)
            k3x, k3s, _, _ = rhs(x + 0.5 * h * k2x, s + 0.5 * h * k2s, u_des, y0h)
            k4x, k4s, _, _ = rhs(x + h * k3x, s + h * k3s, u_des, y01)
            x_new = x + (h / 6.0) * (k1x + 2 * k2x + 2 * k3x + k4x)
            s_new = s + (h / 6.0) * (k1s + 2 * k2s + 2 * k3s + k4s)
            ok = _state_ok(x_new, s_new, car, y01, div_act)  # before the projection, which clips
            if not ok.all():  # cold path: stop the new failures, keep the stopped ones frozen
                for i in np.flatnonzero(alive & ~ok):
                    failures[i] = Failure(float(time[k + 1]), _reason(x_new[i], s_new[i], car.T[i], y01[i], cap))
                    fail_sample[i] = k + 1
                alive &= ok
            if project is not None:
                s_new = project(s_new)
            if not alive.all():
                x_new = np.where(alive[:, None], x_new, x)
                s_new = np.where(alive[:, None], s_new, s)
            x, s = x_new, s_new
            u_prev = u_des if alive.all() else np.where(alive[:, None], u_des, 0.0)
        if on_block is not None:
            on_block(b1, n_steps + 1)
    for i in np.flatnonzero(~alive):  # a stopped scenario has no samples from its failure on
        for v in rec.values():
            v[fail_sample[i]:, i] = np.nan
    return Results(time, rec, {k: SIGNAL_UNITS[k] for k in rec}, batch.labels,
                   meta=_meta(controller, inner, dt_s, duration_s, car, "numpy"),
                   failures=failures)


def _simulate_fused(batch: Batch, controller: OuterController, inner: InnerLoop, dt_s: float, duration_s: float,
                    block_steps: int, on_block: Callable[[int, int], None] | None) -> Results:
    """:func:`simulate` of a PDC-form controller and a shipped inner loop: the controller inside
    :func:`~suspension.core.run_fused` (:func:`suspension.simulation.run.simulate_fused`)."""
    car = batch.car
    ctrl = None if isinstance(controller, PassiveController) else controller
    out = simulate_fused(car.params, batch.roads, ctrl, inner, duration_s=duration_s, dt_s=dt_s,
                         block_steps=block_steps, record=True, labels=batch.labels, car=car, on_block=on_block)
    cap = None if isinstance(inner, IdealActuator) else float(inner.force_limit_n)
    failures = kernel_failures(out["fail_step"], out["bad"], dt_s, car, [cap] * batch.n)
    res: Results = out["results"]
    return Results(res.time_s, res.signals, res.units, batch.labels,
                   meta=_meta(controller, inner, dt_s, duration_s, car, "kernels-fused"), failures=failures)


def _simulate_kernels(batch: Batch, controller: OuterController, inner: InnerLoop, dt_s: float, duration_s: float,
                      block_steps: int, on_block: Callable[[int, int], None] | None) -> Results:
    """:func:`simulate` of a shipped inner loop: the Python controller, one compiled
    :func:`~suspension.core.step_batch` per step for all the physics
    (:func:`suspension.simulation.run.simulate_stepped`)."""
    car = batch.car
    out = simulate_stepped(car.params, batch.roads, controller, inner, duration_s=duration_s, dt_s=dt_s,
                           block_steps=block_steps, record=True, labels=batch.labels, car=car, on_block=on_block)
    cap = None if isinstance(inner, IdealActuator) else float(inner.force_limit_n)
    failures = kernel_failures(out["fail_step"], out["bad"], dt_s, car, [cap] * batch.n)
    for i, reason in out["controller_failures"].items():  # it stopped on the controller's force: say so
        f = failures[i]
        failures[i] = Failure(f.time_s if f is not None else float(duration_s), reason)
    res: Results = out["results"]
    return Results(res.time_s, res.signals, res.units, batch.labels,
                   meta=_meta(controller, inner, dt_s, duration_s, car, "kernels-stepped"), failures=failures)


def _record(rec: dict[str, np.ndarray], k: int, total: int, f: dict, u: np.ndarray, u_des: np.ndarray,
            y0: np.ndarray, x: np.ndarray, extra: dict[str, np.ndarray]) -> None:
    values = {
        "body_accel": f["ysdd"], "deflection": f["deflection"], "deflection_rate": f["deflection_rate"],
        "tyre_deflection": x[:, 3:7] - y0, "road": y0, "force": u, "force_desired": u_des,
        "tyre_load": f["tyre_load"], "bumpstop_force": f["bumpstop_force"],
        "wheel_accel": f["zudd"],
        "heave_accel": f["qbdd"][:, 0], "pitch_accel": f["qbdd"][:, 1], "roll_accel": f["qbdd"][:, 2],
        "heave": x[:, 0], "pitch": x[:, 1], "roll": x[:, 2],
        **extra,
    }
    if k == 0:
        for name, v in values.items():
            rec[name] = np.empty((total,) + np.shape(v))
    for name, v in values.items():
        rec[name][k] = v



def kernel_path(controller: object) -> str:
    """Which compiled driver :func:`simulate` runs ``controller`` on: ``"fused"`` (a PDC-form or passive
    law inside the compiled loop) or ``"stepped"`` (a Python outer controller, one compiled step at a time).

    Parameters
    ----------
    controller : outer controller, ``None`` or ``"passive"``
        As :func:`simulate` takes it.

    Returns
    -------
    str

    Examples
    --------
    >>> kernel_path(None), kernel_path("passive")
    ('fused', 'fused')
    """
    if controller is None or controller == "passive" or isinstance(controller, (PDCController, PassiveController)):
        return "fused"
    return "stepped"


def kernels_cached(paths: Sequence[str] = ("fused",), n: int = 1) -> bool | None:
    """Whether the compiled drivers of ``paths`` (and the metrics' accumulator) for ``n`` scenarios are
    in numba's on-disk cache, so a run starts at once; ``False`` on a first run, when they must be
    compiled first (:data:`FIRST_COMPILE_TEXT`). Nothing is compiled here.

    Parameters
    ----------
    paths : sequence of str
        ``"fused"`` and/or ``"stepped"`` (:func:`kernel_path`).
    n : int
        Scenarios per call (two or more may run on the parallel fused driver).

    Returns
    -------
    bool or None
        ``None`` when it cannot be told (``NUMBA_DISABLE_JIT=1``, or a numba whose cache is read otherwise).

    Raises
    ------
    ParameterError
        A path that is neither ``"fused"`` nor ``"stepped"``.

    Examples
    --------
    >>> kernels_cached(["fused"]) in (True, False, None)
    True
    """
    drivers = [K.accumulate_signals]
    for p in paths:
        if p not in ("fused", "stepped"):
            raise ParameterError(f"paths: {p!r}: must be 'fused' or 'stepped'")
        drivers += [K.fused_driver(n)] if p == "fused" else [K.step_batch, K.actuator_force_batch]
    try:
        # the index of a function's cache: empty when nothing is cached or the source changed since
        return all(bool(d._cache._cache_file._load_index()) for d in drivers)
    except Exception:  # noqa: BLE001 - numba's private cache API: unknown, so no claim is made
        return None
