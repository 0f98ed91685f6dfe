"""Run a study: chunks of scenarios on a serial loop, a local process pool or Dask, one tidy table.

Every chunk is computed by :func:`run_chunk` from the study and the chunk's index alone, so the
table is the same whichever executor ran it. The parent process alone writes files: a finished
chunk goes to ``DIR/chunks/chunk-NNNNN.json`` atomically, a rerun skips the chunks already there
(each is validated when read: a corrupt, emptied, truncated or foreign chunk is redone), and the
table (``results.csv``, ``results.parquet``) and ``summary.png`` are written only when every chunk
is in. A worker that dies takes only its chunk with it: the chunk is retried (twice) and, if it
still fails, reported, with the finished chunks kept.

Everything that can be refused is refused before ``study.json`` or ``chunks/`` is written: the
study (see :func:`suspension.studies.study.parse_study`), the output folder, the Dask address and the
scheduler's reachability, the controllers' designs. A refused sweep leaves nothing behind.

A chunk is one compiled call: every scenario with a PDC-form outer controller (passive, LQR,
H-inf, fuzzy H-inf) runs in one :func:`suspension.simulation.run.simulate_fused` call whatever its
vehicle, actuator, ARC values, inner loop or controller (per-scenario parameter records, metrics
streamed); a Python outer controller (backstepping) runs in one
:func:`~suspension.simulation.run.simulate_stepped` call per controller. The parent parses the
study once and sends each worker only its chunk's scenarios (:class:`ChunkTask`); the worker
builds each distinct road of its chunk once.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import re
import shlex
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from suspension.exceptions import MissingDependencyError, OutputError, ParameterError, ParameterTypeError
from suspension.inputs import read_input
from suspension.model.params import CORNERS, Config
from suspension.model.road import Road
from suspension.outputs import atomic_write_text, check_out_dir, claim_output, provenance, to_json, version, write_table
from suspension.studies.study import (
    ZIP_SEPARATOR,
    Study,
    controller_choice,
    controller_key,
    design_plant,
    make_road,
    parse_study,
    split_config,
)
from suspension.validation import (
    check_callable,
    check_index,
    check_number,
    check_path,
    check_type,
    is_finite_number,
    short_repr,
)

__all__ = ["run_chunk", "ChunkTask", "chunk_task", "build_controllers", "run_study", "ChunkFailed",
           "SweepInterrupted", "check_dask_address", "read_chunk", "ChunkInvalid", "chunk_key", "chunk_text",
           "check_workers", "max_workers", "CHUNK_FORMAT", "ROAD_TABLE_BYTES", "table_units"]

RETRIES = 2
KILL_ENV = "SUSPENSION_FAULT_KILL_CHUNK"  # fault injection for tests: "<chunk>:<marker file>"
DASK_TIMEOUT_S = 5.0  # how long to try reaching a Dask scheduler before refusing the sweep
PROGRESS_EVERY_S = 10.0  # a progress line at most this often when stderr is a log, not a terminal
#: A chunk file's format: its rows and the key of everything that decides their numbers. /3: a row
#: holds every metric of its inner loop's metrics.json (/2 held 75 of them), so /2 chunks are redone.
CHUNK_FORMAT = "suspension-chunk/3"
#: Room for the road tables of one chunk (:class:`_TabulatedRoad`): beyond it a road is evaluated
#: block by block, as the drivers do, so a chunk's memory does not grow with the run's length.
ROAD_TABLE_BYTES = 64 << 20
#: Workers per usable core a sweep may ask for: more only add memory (each spawned worker holds
#: numpy and the compiled kernels, about 0.2 GB) and contention.
WORKERS_PER_CORE = 2
#: What a sweep writes into its folder.
SWEEP_OUTPUTS = ("results.csv", "results.parquet", "summary.png")
_DASK_ADDRESS = re.compile(r"^[a-z][a-z0-9+.-]*://(\[[0-9A-Fa-f:.]+\]|[^\s/:\[\]]+):(\d{1,5})$")


class ChunkFailed(RuntimeError):
    """Chunks that failed on every try; the finished ones are kept for a rerun."""


class SweepInterrupted(KeyboardInterrupt):
    """An interrupted sweep; the message says how many chunks are written and how to resume."""


class ChunkInvalid(ValueError):
    """A chunk file that does not hold the rows it should; it is redone."""


def _study_hash(src: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(src, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _fault_injection(k: int) -> None:
    spec = os.environ.get(KILL_ENV)
    if not spec:
        return
    chunk, _, marker = spec.partition(":")
    if int(chunk) == k and not Path(marker).exists():
        Path(marker).write_text("killed once\n")
        os._exit(17)  # a worker dying mid-chunk, as a crash or an OOM kill would


def _base_config(study: Study) -> Config:
    """The design plant, the configuration the controllers are made for (:func:`~.study.design_plant`)."""
    return design_plant(study)


@dataclass(frozen=True)
class ChunkTask:
    """What a worker needs for one chunk, and no more: the chunk's own scenarios.

    The parent parses and validates the study once and sends each worker its chunk's scenarios,
    so a worker never re-parses the study nor builds another chunk's roads.

    Attributes
    ----------
    k : the chunk's index.
    duration_s, dt_s : the run's length and step.
    base : the study's fixed vehicle/actuator/ARC values (the vehicle the controllers are designed for).
    items : ``(scenario index, scenario dict)`` of the chunk, in order.
    controllers : the chunk's outer controllers by :func:`~suspension.studies.study.controller_key`
        (the name, for a row that sets none of its controller's gains or design), built once by the
        parent (``None`` for passive): a worker neither loads nor re-certifies a design.
    batched : ``False``: each scenario alone (the reference path; see :func:`run_chunk`).
    wk_sos : the ISO 2631-1 Wk filter at ``dt_s`` (:func:`suspension.simulation.metrics.wk_sos`),
        designed by the parent, so a worker never imports scipy.signal (~1 s per cold worker).
    config : the study's base configuration (:attr:`~suspension.studies.study.Study.base`; ``None``: the defaults).
    plant : the design plant (:func:`~suspension.studies.study.design_plant`), for each row's
        ``design_certified_for_plant``; ``None``: each row's own plant.
    """

    k: int
    duration_s: float
    dt_s: float
    base: dict[str, Any]
    items: tuple[tuple[int, dict[str, Any]], ...]
    controllers: dict[str, Any]
    batched: bool = True
    wk_sos: np.ndarray | None = None
    config: Config | None = None
    plant: Config | None = None


def chunk_task(study: Study, k: int, controllers: dict[str, Any] | None = None, *,
               batched: bool = True) -> ChunkTask:
    """The :class:`ChunkTask` of chunk ``k`` of a parsed ``study``.

    Parameters
    ----------
    study : a parsed study (:func:`suspension.studies.study.parse_study`).
    k : a chunk index, ``0 <= k < study.n_chunks``.
    controllers : controllers already built, by name (see :func:`build_controllers`); the
        chunk's others are built here.
    batched : ``False``: the task runs each scenario alone.

    Returns
    -------
    ChunkTask

    Raises
    ------
    ParameterError
        ``k`` is not a chunk of the study.

    Examples
    --------
    >>> from suspension.studies.study import parse_study
    >>> s = parse_study({"study": {"duration_s": 0.1}, "parameters": {"road.height_m": [0.02, 0.05]}})
    >>> [i for i, _ in chunk_task(s, 0).items]
    [0, 1]
    """
    check_type("study", study, Study, "a parsed Study (load_study, parse_study)")
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 0 <= k < study.n_chunks:
        raise ParameterError(f"chunk k = {k!r}: must be a whole number in 0..{study.n_chunks - 1}")
    items = tuple(study.chunk(int(k)))
    names = {controller_key(s) for _, s in items}
    have = dict(controllers or {})
    missing = names - set(have)
    if missing:
        have.update(build_controllers(study, missing))
    from suspension.simulation.metrics import wk_sos

    return ChunkTask(int(k), study.duration_s, study.dt_s, _base_fixed(study), items,
                     {n: have[n] for n in sorted(names)}, bool(batched), wk_sos(study.dt_s), study.base,
                     _base_config(study))


def build_controllers(study: Study, names: set[str] | None = None, *,
                      on_solve: Callable[[str, int, int, Any], None] | None = None) -> dict[str, Any]:
    """Each outer controller of ``study`` (or just ``names``), built once for the design plant.

    The design plant is :func:`~suspension.studies.study.design_plant` (the base with the study's
    fixed vehicle/actuator/arc values); each controller gets its rows' own gains, preset, design
    file and ``design.*`` overrides (:func:`suspension.scenario.controller_config`).

    Parameters
    ----------
    study : a parsed study.
    names : controller keys (:func:`~suspension.studies.study.controller_key`: the name, for rows
        that set none of its gains or design); default every one the study uses.
    on_solve : called as ``(controller key, k, n, spec)`` before the ``k``-th of the ``n`` designs is
        solved (20-150 s each; not when it is shipped or cached; :func:`run_study` logs it).

    Returns
    -------
    dict
        key -> controller; ``"passive"`` -> ``None`` (the zero gain of the fused loop).

    Raises
    ------
    ParameterError
        A design that is missing or not certified.

    Examples
    --------
    >>> from suspension.studies.study import parse_study
    >>> s = parse_study({"study": {"duration_s": 0.1}, "parameters": {"road.height_m": 0.02}})
    >>> build_controllers(s)
    {'passive': None}
    """
    from suspension.design import DesignCache
    from suspension.scenario import build_controller, controller_config

    check_type("study", study, Study, "a parsed Study (load_study, parse_study)")
    base = _base_config(study)
    rows: dict[str, dict[str, Any]] = {}
    for s in study.scenarios:
        rows.setdefault(controller_key(s), s)
    wanted = sorted(names if names is not None else rows)
    unknown = [n for n in wanted if n not in rows]
    if unknown:
        raise ParameterError(f"names = {unknown[0]!r}: not a controller of this study; it has {', '.join(rows)}")
    cache = DesignCache.from_environment()  # the parent (an application) solves and caches a design once
    from suspension.registry import DESIGN_RULES

    designed = [n for n in wanted if rows[n]["controller"] in DESIGN_RULES]

    def note(key: str) -> Callable[[Any], None] | None:
        if on_solve is None or key not in designed:
            return None
        return lambda spec: on_solve(key, designed.index(key) + 1, len(designed), spec)
    out: dict[str, Any] = {}
    for n in wanted:
        s = rows[n]
        if s["controller"] == "passive":
            out[n] = None
            continue
        cfg = controller_config(split_config(s, study.base)[0], base)
        out[n] = build_controller(controller_choice(s), cfg, cache=cache, on_solve=note(n))
    return out


def _base_fixed(study: Study) -> dict[str, Any]:
    return {k: v for k, v in study.scenarios[0].items()
            if k not in study.swept and k.partition(".")[0] in ("vehicle", "actuator", "arc", "research")}


def run_chunk(source: dict[str, Any] | Study | ChunkTask, k: int | None = None, *,
              batched: bool = True) -> list[dict[str, Any]]:
    """Rows (inputs and metrics) of chunk ``k`` of a study: a pure function.

    One row per scenario, always, with a ``status`` column: ``"ok"``, or why the scenario stopped
    (``"diverged at t = ... s: ..."``); a stopped scenario's metric cells are ``None`` (empty).

    Every scenario whose outer controller is in PDC form (passive, LQR, H-inf, fuzzy H-inf) runs in
    one call of :func:`suspension.simulation.run.simulate_fused`, whatever its vehicle, actuator,
    ARC values, inner loop or controller; the other controllers (backstepping) run in one
    :func:`~suspension.simulation.run.simulate_stepped` call per controller. Roads are built once
    per distinct road within the chunk, controllers once per name (their designs come from the
    cache that :func:`run_study` filled).

    Parameters
    ----------
    source : the study's dict (as read from its file), a parsed :class:`Study`, or a
        :class:`ChunkTask` (then ``k``, if given, must be its chunk, and ``batched`` is the task's).
    k : the chunk's index.
    batched : ``False`` runs each scenario alone through the same drivers: the reference path
        that the batched one must equal to the last bit (for tests and ``benchmarks/sweep.py``).

    Returns
    -------
    list of dict
        One row per scenario of the chunk, in order.

    Raises
    ------
    ParameterError
        A study that does not parse, or ``k`` not a chunk of it.

    Examples
    --------
    >>> src = {"study": {"duration_s": 0.05}, "parameters": {"road.height_m": [0.02, 0.05]}}
    >>> [(r["scenario"], r["status"]) for r in run_chunk(src, 0)]
    [(0, 'ok'), (1, 'ok')]
    """
    if not isinstance(source, (dict, Study, ChunkTask)):
        raise ParameterTypeError(f"source = {short_repr(source)}: must be a study's dict, a Study or a ChunkTask")
    if isinstance(source, ChunkTask):
        if k is not None and k != source.k:
            raise ParameterError(f"chunk k = {k!r}: the task is chunk {source.k}")
        task = source
    else:
        study = source if isinstance(source, Study) else parse_study(source)
        task = chunk_task(study, k, batched=batched)  # type: ignore[arg-type]
    return _run_task(task)


def _run_task(task: ChunkTask) -> list[dict[str, Any]]:
    from suspension.controllers.pdc import PDCController
    from suspension.registry import make_inner
    from suspension.simulation.run import simulate_fused, simulate_stepped

    _fault_injection(task.k)
    total = int(round(task.duration_s / task.dt_s)) + 1
    roads: dict[str, Any] = {}  # one object per distinct road: built once, sampled once per run
    budget = [ROAD_TABLE_BYTES]  # the chunk's room for road tables, shared by its roads
    from suspension.scenario import design_certified_for_plant

    vehicles, road_of, inners, ctrl_of, certified = [], [], [], [], []
    for _, s in task.items:
        cfg, spec = split_config(s, task.config)
        key = json.dumps(spec, sort_keys=True)
        if key not in roads:
            roads[key] = _TabulatedRoad(make_road(spec), task.dt_s, total, budget)
        vehicles.append(cfg.vehicle)
        road_of.append(roads[key])
        inners.append(make_inner(s["inner"], cfg))
        ctrl_of.append(task.controllers[controller_key(s)])  # passive: None, exactly zero force
        certified.append(design_certified_for_plant(s["controller"], cfg, task.plant))
    n = len(task.items)
    fused = [i for i in range(n) if ctrl_of[i] is None or isinstance(ctrl_of[i], PDCController)]
    stepped: dict[str, list[int]] = {}
    for i in sorted(set(range(n)) - set(fused)):
        stepped.setdefault(controller_key(task.items[i][1]), []).append(i)
    # (driver, scenario indices) per call: one fused call for the chunk, one stepped per controller
    calls = [("fused", fused)] if fused else []
    calls += [("stepped", idx) for idx in stepped.values()]
    if not task.batched:
        calls = [(kind, [i]) for kind, idx in calls for i in idx]
    metrics: list[dict[str, Any] | None] = [None] * n
    status = [""] * n
    engine = [""] * n
    for kind, idx in calls:
        args = ([vehicles[i] for i in idx], [road_of[i] for i in idx])
        ins = [inners[i] for i in idx]
        if kind == "fused":
            out = simulate_fused(*args, [ctrl_of[i] for i in idx], ins, duration_s=task.duration_s,
                                 dt_s=task.dt_s, record=False, metrics=True, wk_sos=task.wk_sos)
        else:
            out = simulate_stepped(*args, ctrl_of[idx[0]], ins, duration_s=task.duration_s, dt_s=task.dt_s,
                                   record=False, metrics=True, wk_sos=task.wk_sos)
        for j, i in enumerate(idx):
            fs, fc = int(out["fail_step"][j]), int(out["fail_code"][j])
            status[i] = "ok" if fs < 0 else _failure_status(fs, fc, task.dt_s)
            metrics[i] = out["metrics"][j] if fs < 0 else None
            engine[i] = f"kernels-{kind}"
    rows = []
    columns = _metric_columns(s["inner"] for _, s in task.items)
    for i, (idx, s) in enumerate(task.items):
        m = metrics[i]
        row = {"scenario": idx, **{f"in.{n_}": v for n_, v in s.items()}, "engine": engine[i], "status": status[i],
               "design_certified_for_plant": certified[i]}
        # the same columns from either driver, every metric of metrics.json for the chunk's inner loops
        # (a metric of another inner loop than the row's: empty); a diverged scenario has only its status
        row.update({key: None if m is None else m.get(key) for key in columns})
        row["peak_deflection_ratio_max"] = (None if m is None else
                                            max(m[f"peak_deflection_ratio_{c}"] for c in CORNERS))
        rows.append(row)
    return rows


class _TabulatedRoad(Road):
    """A road evaluated once over a run's whole time grid (t, t + dt/2, t + dt of every step, as
    the drivers sample it), then served block by block from that table.

    Why: an ISO 8608 road costs far more per call than the compiled step; a chunk's scenarios share
    a handful of roads. The road is pointwise in time, so a table row is the very number a direct
    evaluation gives (a grid the table does not hold is passed to the road itself).

    A table takes ``total`` x 3 samples x 4 corners x 2 (height, velocity) x 8 bytes (about 0.2 kB a
    step) per wheelbase: only while the chunk's ``budget`` (bytes, shared by its roads) has room;
    past it the road is evaluated block by block, so a long run's memory stays flat.
    """

    def __init__(self, road: Road, dt_s: float, total: int, budget: list[int] | None = None) -> None:
        self.road, self.speed_mps, self.dt_s, self.total = road, road.speed_mps, dt_s, total
        self.budget = budget if budget is not None else [ROAD_TABLE_BYTES]
        self.grid: np.ndarray | None = None  # built with the first table
        self.tables: dict[float, tuple[np.ndarray, np.ndarray]] = {}

    def profile(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.road.profile(x)

    def slope(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.road.slope(x)

    def check_run(self, *args: Any, **kw: Any) -> Any:
        return self.road.check_run(*args, **kw)

    def describe(self) -> dict[str, Any]:
        return self.road.describe()

    def corner_inputs(self, t: np.ndarray, wheelbase_m: float) -> tuple[np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        key = float(wheelbase_m)
        if key not in self.tables:
            need = 3 * self.total * (4 * 2 * 8 + (8 if self.grid is None else 0))
            if need > self.budget[0]:  # no room: evaluated as the drivers would, block by block
                return self.road.corner_inputs(t, wheelbase_m)
            self.budget[0] -= need
            if self.grid is None:
                g = self.dt_s * np.arange(self.total)  # built as the drivers build their sample times
                self.grid = np.concatenate([g[:, None], g[:, None] + 0.5 * self.dt_s, g[:, None] + self.dt_s],
                                           axis=1).ravel()
            self.tables[key] = self.road.corner_inputs(self.grid, wheelbase_m)
        lo = 3 * int(round(t[0] / self.dt_s)) if t.size else 0
        hi = lo + t.size
        if t.size % 3 or hi > self.grid.size or not np.array_equal(t, self.grid[lo:hi]):
            return self.road.corner_inputs(t, wheelbase_m)
        disp, vel = self.tables[key]
        return disp[lo:hi], vel[lo:hi]


def _failure_status(fail_step: int, fail_code: int, dt_s: float) -> str:
    from suspension import core as K
    from suspension.simulation.results import Failure

    why = {K.FAIL_NONFINITE: "non-finite state", K.FAIL_BOUND: "state beyond the divergence bounds"}
    return str(Failure(fail_step * dt_s, why.get(fail_code, f"failure code {fail_code}")))


def _chunk_path(out: Path, k: int) -> Path:
    return out / "chunks" / f"chunk-{k:05d}.json"


def check_dask_address(address: str) -> str:
    """Refuse a Dask address that is neither ``'local'`` nor ``scheme://host:port`` (port 1-65535).

    Parameters
    ----------
    address : str
        The value of ``--dask``.

    Returns
    -------
    str
        ``address``, unchanged.

    Raises
    ------
    ParameterError
        Any other value (nothing is contacted: the form alone is checked).

    Examples
    --------
    >>> check_dask_address("tcp://10.0.0.5:8786")
    'tcp://10.0.0.5:8786'
    >>> check_dask_address("10.0.0.5")
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: --dask = '10.0.0.5': must be 'local' (a LocalCluster) or a ...
    """
    m = _DASK_ADDRESS.match(address) if isinstance(address, str) else None
    if address == "local" or (m and 1 <= int(m.group(2)) <= 65535):
        return address
    raise ParameterError(f"--dask = {address!r}: must be 'local' (a LocalCluster) or a scheduler address"
                         " scheme://host:port, e.g. tcp://10.0.0.5:8786")


def _metric_columns(inners: Any) -> list[str]:
    """The metric columns of rows through these inner loops: every metric their ``metrics.json`` has
    (:func:`suspension.simulation.names.inner_metric_names`), in its order."""
    from suspension.simulation.names import inner_metric_names

    return inner_metric_names(sorted(set(inners)))


def _required_columns(study: Study, k: int) -> tuple[set[str], list[tuple[int, dict[str, Any]]]]:
    items = study.chunk(k)
    names = {f"in.{n}" for _, s in items for n in s}
    metric = _metric_columns(s["inner"] for _, s in items)
    return {"scenario", "engine", "design_certified_for_plant", "peak_deflection_ratio_max", *metric, *names}, items


def table_units(columns: Sequence[str]) -> dict[str, str]:
    """The unit of each metric column of a sweep table (its metrics and ``peak_deflection_ratio_max``,
    :mod:`suspension.simulation.names`); input and status columns have none here.

    Parameters
    ----------
    columns : sequence of str
        The table's columns.

    Returns
    -------
    dict of str to str

    Examples
    --------
    >>> table_units(["scenario", "in.road.height_m", "rms_body_accel_FR", "peak_deflection_ratio_max"])
    {'rms_body_accel_FR': 'm/s^2', 'peak_deflection_ratio_max': '-'}
    """
    from suspension.simulation.names import is_metric, unit

    return {c: unit(c) for c in columns if is_metric(c) or c == "peak_deflection_ratio_max"}


def chunk_key(study: Study, k: int, designs: dict[str, str | None] | None = None) -> dict[str, Any]:
    """Everything that decides the numbers of chunk ``k``: what its file carries and is checked against.

    Parameters
    ----------
    study : Study
    k : int
        The chunk's index.
    designs : dict, optional
        The design hash of each controller that has one (:func:`build_controllers`' designs);
        default none.

    Returns
    -------
    dict
        ``study_hash`` (of the study as written), ``chunk``, ``chunk_size``, ``duration_s``,
        ``dt_s``, ``scenarios`` (the chunk's scenarios in full), ``controllers`` (controller key ->
        design hash or None), ``config`` (the study's base configuration, ``sweep --config``; None:
        the defaults) and ``suspension_version``.

    Examples
    --------
    >>> from suspension.studies.study import parse_study
    >>> s = parse_study({"study": {"duration_s": 0.05}, "parameters": {"road.height_m": [0.02, 0.05]}})
    >>> key = chunk_key(s, 0)
    >>> key["duration_s"], key["controllers"], key["scenarios"][1]["road.height_m"]
    (0.05, {'passive': None}, 0.05)
    """
    items = study.chunk(k)
    names = sorted({controller_key(sc) for _, sc in items})
    return {"study_hash": _study_hash(study.source), "chunk": int(k), "chunk_size": study.chunk_size,
            "duration_s": study.duration_s, "dt_s": study.dt_s, "scenarios": [sc for _, sc in items],
            "controllers": {n: (designs or {}).get(n) for n in names},
            "config": None if study.base is None else study.base.to_dict(), "suspension_version": version()}


def chunk_text(study: Study, k: int, rows: list[dict[str, Any]], designs: dict[str, str | None] | None = None) -> str:
    """The text of chunk ``k``'s file: its :func:`chunk_key` and its rows, strict JSON.

    Parameters
    ----------
    study : Study
    k : int
    rows : list of dict
        The chunk's rows (:func:`run_chunk`).
    designs : dict, optional
        As for :func:`chunk_key`.

    Returns
    -------
    str

    Examples
    --------
    >>> from suspension.studies.study import parse_study
    >>> s = parse_study({"study": {"duration_s": 0.05}, "parameters": {"road.height_m": [0.02, 0.05]}})
    >>> sorted(json.loads(chunk_text(s, 0, run_chunk(s, 0))))
    ['format', 'key', 'rows']
    """
    return to_json({"format": CHUNK_FORMAT, "key": chunk_key(study, k, designs), "rows": rows},
                   what=f"chunk {k}", indent=None)


def _first_difference(a: Any, b: Any, path: str) -> tuple[str, Any, Any]:
    """Where two nested records first differ: (dotted path, a's value, b's value); one field, not the whole
    record (a base config differs in one value, and the message is printed per chunk).

    Examples
    --------
    >>> _first_difference({"vehicle": {"m": 1300.0, "k": 1.0}}, {"vehicle": {"m": 1500.0, "k": 1.0}}, "config")
    ('config.vehicle.m', 1300.0, 1500.0)
    """
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b), key=str):
            if a.get(k, "(none)") != b.get(k, "(none)"):
                return _first_difference(a.get(k, "(none)"), b.get(k, "(none)"), f"{path}.{k}")
    if isinstance(a, dict) or isinstance(b, dict):  # a base configuration on one side only
        return (path, "a base configuration (sweep --config)" if isinstance(a, dict) else a,
                "a base configuration (sweep --config)" if isinstance(b, dict) else b)
    return path, a, b


def _key_mismatch(have: Any, want: dict[str, Any]) -> str | None:
    """Why a chunk's key is not this chunk's (``None``: it is)."""
    if not isinstance(have, dict):
        return f"its key is a {type(have).__name__}, not an object"
    for name in ("study_hash", "chunk", "chunk_size", "duration_s", "dt_s", "config", "suspension_version"):
        if have.get(name) != want[name]:
            where, got, own = _first_difference(have.get(name), want[name], name)
            return f"made with {where} = {got!r}; this study's is {own!r}"
    scen = have.get("scenarios")
    if not isinstance(scen, list) or len(scen) != len(want["scenarios"]):
        return "made for other scenarios"
    for i, (a, b) in enumerate(zip(scen, want["scenarios"], strict=True)):
        if a != b:
            diff = sorted(n for n in set(a) | set(b) if a.get(n, "(none)") != b.get(n, "(none)")) \
                if isinstance(a, dict) else ["(not an object)"]
            n = diff[0]
            got = a.get(n, "(none)") if isinstance(a, dict) else a
            return (f"made for another scenario {i} of the chunk: {n} = {got!r}, this study has"
                    f" {b.get(n, '(none)')!r}")
    ctl = have.get("controllers")
    if ctl != want["controllers"]:
        if not isinstance(ctl, dict):
            return "made with other controllers"
        n = next((n for n in sorted(set(ctl) | set(want["controllers"])) if ctl.get(n) != want["controllers"].get(n)),
                 "?")
        return (f"made with controller {n}'s design {ctl.get(n)!r}; this study's is"
                f" {want['controllers'].get(n)!r}")
    return None


def read_chunk(study: Study, k: int, text: str, designs: dict[str, str | None] | None = None) -> list[dict[str, Any]]:
    """The rows of chunk ``k`` of ``study`` from a chunk file's text, validated.

    A valid chunk is strict JSON: an object with ``format`` :data:`CHUNK_FORMAT`, a ``key`` equal
    to :func:`chunk_key` of this study and chunk (study hash, duration, step, the chunk's scenarios
    in full, the controllers' design hashes, the package version: what decides its numbers), and
    ``rows``: one row (an object) per scenario of the chunk, in order, each with ``scenario`` equal
    to the scenario's index, the scenario's inputs (``in.<name>``) equal to the study's, every
    metric column, and numbers or null for metrics.

    Parameters
    ----------
    study : Study
        The study the chunk belongs to.
    k : int
        The chunk's index.
    text : str
        The chunk file's text.
    designs : dict, optional
        The design hash of each controller with one (as for :func:`chunk_key`).

    Returns
    -------
    list of dict
        One row per scenario of the chunk.

    Raises
    ------
    ChunkInvalid
        Why the text is not chunk ``k`` of this study.

    Examples
    --------
    >>> from suspension.studies.study import parse_study
    >>> s = parse_study({"study": {"duration_s": 0.05}, "parameters": {"road.height_m": [0.02, 0.05]}})
    >>> text = chunk_text(s, 0, run_chunk(s, 0))
    >>> [r["in.road.height_m"] for r in read_chunk(s, 0, text)]
    [0.02, 0.05]
    >>> longer = parse_study({"study": {"duration_s": 0.1}, "parameters": {"road.height_m": [0.02, 0.05]}})
    >>> read_chunk(longer, 0, text)
    Traceback (most recent call last):
    ...
    suspension.studies.sweep.ChunkInvalid: made with study_hash = '...'; this study's is '...'
    """
    check_type("study", study, Study, "a parsed Study (load_study, parse_study)")
    check_index("k", k, study.n_chunks, "chunk")
    check_type("text", text, str)

    def no_nan(c: str) -> Any:
        raise ChunkInvalid(f"holds {c}, not strict JSON")

    try:
        data = json.loads(text, parse_constant=no_nan)
    except json.JSONDecodeError as exc:
        raise ChunkInvalid(f"not valid JSON ({exc.msg} at line {exc.lineno})") from None
    if not isinstance(data, dict) or data.get("format") != CHUNK_FORMAT:
        what = f"format {data.get('format')!r}" if isinstance(data, dict) else f"a {type(data).__name__}"
        raise ChunkInvalid(f"holds {what}, not a {CHUNK_FORMAT} chunk (written by another version, or not a chunk)")
    why = _key_mismatch(data.get("key"), chunk_key(study, k, designs))
    if why:
        raise ChunkInvalid(why)
    rows = data.get("rows")
    required, items = _required_columns(study, k)
    if not isinstance(rows, list):
        raise ChunkInvalid(f"its rows are a {type(rows).__name__}, not a list")
    if len(rows) != len(items):
        raise ChunkInvalid(f"holds {len(rows)} rows; the chunk has {len(items)} scenarios")
    keys = None
    for row, (idx, s) in zip(rows, items, strict=True):
        if not isinstance(row, dict):
            raise ChunkInvalid(f"a row is a {type(row).__name__}, not an object")
        if row.get("scenario") != idx:
            raise ChunkInvalid(f"row for scenario {row.get('scenario')!r} where scenario {idx} belongs")
        missing = sorted(required - set(row))
        if missing:
            raise ChunkInvalid(f"scenario {idx}: column {missing[0]!r} is missing")
        if keys is not None and set(row) != keys:
            raise ChunkInvalid(f"scenario {idx}: its columns differ from the chunk's other rows")
        keys = set(row)
        for n, v in s.items():
            if row[f"in.{n}"] != v:
                raise ChunkInvalid(f"scenario {idx}: in.{n} = {row[f'in.{n}']!r}, the study has {v!r}")
        for c, v in row.items():
            if c == "design_certified_for_plant":  # True, False, or empty (no LMI design): not a number
                if v is not None and not isinstance(v, bool):
                    raise ChunkInvalid(f"scenario {idx}: {c} = {v!r} is not true, false or null")
            elif not c.startswith("in.") and c not in ("engine", "status") and v is not None and (
                    isinstance(v, bool) or not isinstance(v, (int, float))):
                raise ChunkInvalid(f"scenario {idx}: {c} = {v!r} is not a number")
    return rows


def _clean_rows(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Non-finite metric values become null: a failed scenario keeps its row with empty cells."""
    return [{k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in r.items()} for r in rows]


@contextmanager
def _dask_client(address: str, timeout_s: float) -> Iterator[Any]:
    """A connected Dask client (and its LocalCluster for 'local'), or one ParameterError."""
    try:
        import dask
        from distributed import Client, LocalCluster
    except ImportError:
        raise MissingDependencyError("--dask needs dask.distributed: pip install 'suspension[studies]'") from None
    cluster = None
    with dask.config.set({"distributed.comm.timeouts.connect": f"{timeout_s}s"}):
        try:
            if address == "local":
                # the workers' own logs off: a task's error reaches the client as its exception, and at
                # shutdown a worker's heartbeat to the closed scheduler logged a CommClosedError traceback
                # after a run that had succeeded
                cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                       silence_logs=logging.CRITICAL)
                client = Client(cluster)
            else:
                client = Client(address, timeout=f"{timeout_s}s")
        except (OSError, TimeoutError, ValueError, RuntimeError) as exc:
            if cluster is not None:
                cluster.close()
            why = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            what = "start a local Dask cluster" if address == "local" else f"reach the Dask scheduler at {address}"
            raise ParameterError(f"--dask = {address!r}: cannot {what}: {why}") from None
    try:
        yield client
    finally:
        quiet = logging.getLogger("distributed")
        level = quiet.level
        quiet.setLevel(logging.CRITICAL)  # the same shutdown noise from this process's side
        try:
            client.close()
            if cluster is not None:
                cluster.close()
        finally:
            quiet.setLevel(level)


def _designs(controllers: dict[str, Any]) -> dict[str, str | None]:
    """The design hash of each (non-passive) controller, for the provenance."""
    return {n: getattr(c, "design_sha256", None) for n, c in controllers.items() if n != "passive"}


def _design_records(controllers: dict[str, Any]) -> dict[str, Any]:
    """The preset and membership each design controller flies, for the provenance."""
    from suspension.outputs import design_record

    return {n: rec for n, c in controllers.items() if (rec := design_record(c)) is not None}


def run_study(study: Study, out: str | Path, *, executor: str = "process", workers: int | None = None,
              dask: str | None = None, progress: bool = True,
              log: Callable[[str], None] | None = None,
              argv: Sequence[str] | None = None, dask_timeout_s: float = DASK_TIMEOUT_S,
              batched: bool = True, config_file: str | None = None) -> Path:
    """Run every chunk not yet done (or not valid), then write the table and plots.

    Parameters
    ----------
    study : a parsed study (:func:`suspension.studies.study.load_study`).
    out : output folder; ``study.json``, ``chunks/``, ``results.csv``/``.parquet``, ``summary.png``.
    executor : ``"process"`` (a local pool of ``workers``) or ``"serial"``.
    dask : ``'local'`` or a scheduler address ``scheme://host:port``; overrides ``executor``.
    progress : show progress (a bar on a terminal, a line at most every 10 s otherwise).
    log : where messages go (default: this module's logger, at WARNING).
    argv : the command line, recorded in the provenance.
    dask_timeout_s : how long to try reaching the scheduler before refusing.
    batched : ``False`` runs each scenario alone (the reference path: the table must not change).
    config_file : the file the study's base configuration came from (``sweep --config``): recorded in
        the provenance and named in summary.png's title.

    Returns
    -------
    Path
        ``out/results.csv``.

    Raises
    ------
    ParameterError
        Before anything is written: a folder that cannot be written or holds another study, a bad
        Dask address or an unreachable scheduler, a design that cannot be built, ``workers``
        outside 1 .. :func:`max_workers` (:func:`check_workers`; a ``ParameterTypeError`` if not
        a whole number).
    ChunkFailed
        Chunks that failed on every try (the finished ones are kept).
    SweepInterrupted
        Ctrl-C; the finished chunks are kept and a rerun resumes.

    Examples
    --------
    >>> import csv, tempfile, pathlib
    >>> from suspension.studies.study import parse_study
    >>> s = parse_study({"study": {"duration_s": 0.05}, "parameters": {"road.height_m": [0.02, 0.05]}})
    >>> path = run_study(s, pathlib.Path(tempfile.mkdtemp()) / "run", executor="serial", progress=False)
    >>> rows = list(csv.DictReader(path.read_text().splitlines()))
    >>> [r["in.road.height_m"] for r in rows], sorted(p.name for p in path.parent.iterdir() if p.name[0] != ".")
    (['0.02', '0.05'], ['chunks', 'results.csv', 'results.parquet', 'study.json', 'summary.png'])
    """
    workers = _check_run_args(study, out, executor, workers, log, dask_timeout_s)
    out = check_out_dir(out)
    if log is None:  # the library never prints: messages go to logging unless the caller takes them
        log = logging.getLogger(__name__).warning
    if dask is not None:
        check_dask_address(dask)
    command = None if argv is None else shlex.join(["suspension", *argv])
    # the folder is this sweep's from before the study's hash is compared to the end: a second
    # sweep (or any run) into it meanwhile is refused at once
    with claim_output(out, command=command, files=(*SWEEP_OUTPUTS, "study.json", "chunks"), sweep=True) as claim:
        h = _study_hash(study.source)
        meta_path = out / "study.json"
        if os.path.lexists(meta_path):
            try:
                old = json.loads(read_input(meta_path, "study metadata").decode("utf-8")).get("hash")
            except (ParameterError, ValueError, AttributeError):
                old = None  # unreadable: the chunks are checked against this study one by one, by their keys
                log(f"{meta_path} is not readable study metadata; rewriting it")
            if old is not None and old != h:
                raise ParameterError(f"--out {str(out)!r}: holds the chunks of another study (hash {old});"
                                     " use a new folder")
        base = _base_config(study)
        pool = None
        if dask is None and executor != "serial" and (workers or 2) > 1:
            # start the workers now: their imports and kernel loading overlap the parent's design
            # loading and chunk preparation below, instead of following them
            pool = _start_pool(min(workers or max_workers() // WORKERS_PER_CORE, study.n_chunks))
        try:
            return _run_study(study, out, pool, executor=executor, workers=workers, dask=dask, progress=progress,
                              log=log, argv=argv, dask_timeout_s=dask_timeout_s, batched=batched, base=base, h=h,
                              meta_path=meta_path, claim=claim, config_file=config_file)
        except SweepInterrupted:
            raise
        except KeyboardInterrupt:  # before the chunks were under way (designs, the scheduler) or after them
            if not meta_path.exists():
                raise KeyboardInterrupt("interrupted; nothing was written") from None
            n = sum(1 for k in range(study.n_chunks) if _chunk_path(out, k).exists())
            raise SweepInterrupted(
                f"interrupted: {n} of {study.n_chunks} chunks are written in {out / 'chunks'}; run the same"
                " command again to resume (only the missing chunks are computed)") from None
        finally:
            if pool is not None:
                _stop_pool(pool)


EXECUTORS = ("process", "serial")


def _check_run_args(study: Any, out: Any, executor: Any, workers: Any, log: Any, dask_timeout_s: Any) -> int | None:
    """run_study's arguments, each refused naming it (before anything is written); the checked ``workers``."""
    check_type("study", study, Study, "a parsed Study (load_study, parse_study)")
    check_path("out", out)
    if executor not in EXECUTORS:
        raise ParameterError(f"executor = {short_repr(executor)}: must be one of {', '.join(EXECUTORS)}")
    workers = check_workers(workers)  # 1 .. what this machine can run, whatever the executor
    if log is not None:
        check_callable("log", log, "a callable (message) -> None")
    check_number("dask_timeout_s", dask_timeout_s, lo=0.0, unit="s", whole=True)
    return workers


def _run_study(study: Study, out: Path, pool: Any, *, executor: str, workers: int | None, dask: str | None,
               progress: bool, log: Callable[[str], None], argv: Sequence[str] | None, dask_timeout_s: float,
               batched: bool, base: Config, h: str, meta_path: Path, claim: Any,
               config_file: str | None = None) -> Path:
    # each controller built once, here: a design that is missing or not certified is refused
    # before anything is written, and the workers get the built controllers with their chunks
    controllers = build_controllers(study, on_solve=lambda name, k, n, spec: log(
        f"solving design {k} of {n} ({spec.name}, {name}) for the study's design plant (once: it is cached"
        " afterwards) ..."))
    designs = _designs(controllers)
    prov = provenance(base, argv=argv, controller=sorted({s["controller"] for s in study.scenarios}),
                      inner=sorted({s["inner"] for s in study.scenarios}), design_sha256=designs or None,
                      road="per row: the in.road.* columns", dt_s=study.dt_s, duration_s=study.duration_s,
                      engine="per row: the engine column (kernels-fused: PDC-form controllers in the compiled loop,"
                      " kernels-stepped: a Python outer controller on the compiled kernels)",
                      study_hash=h, design_by_controller=_design_records(controllers), config_file=config_file)
    # results.csv has no room for units: study.json carries them (the parquet table's fields too)
    units = table_units([*_metric_columns(s["inner"] for s in study.scenarios), "peak_deflection_ratio_max"])
    meta = to_json({"hash": h, "name": study.name, "scenarios": len(study.scenarios), "chunks": study.n_chunks,
                    "provenance": prov, "units": units, "study": study.source}, what="study.json", indent=1)
    with _executor(dask, dask_timeout_s) as client:  # a scheduler is reached before anything is written
        created = bool(claim.created)
        rows: dict[int, list[dict[str, Any]]] = {}

        def write_error(path: Path, exc: OSError) -> OutputError:
            if not rows and not any(_chunk_path(out, k).exists() for k in range(study.n_chunks)):
                _remove_run(out, created)  # nothing computed yet: leave nothing behind
                kept = "nothing was kept"
            else:
                kept = (f"the finished chunks are kept in {str(out / 'chunks')!r}: free some space and run the same"
                        " command again to resume")
            return OutputError(f"cannot write {str(path)!r}: {exc.strerror or type(exc).__name__}; {kept}")

        try:
            (out / "chunks").mkdir(parents=True, exist_ok=True)
            _clean_stale_chunks(out)
            atomic_write_text(meta_path, meta)
        except OSError as exc:
            raise write_error(meta_path, exc) from None
        rows.update(_done_chunks(study, out, log, designs))
        todo = [k for k in range(study.n_chunks) if k not in rows]
        if len(todo) < study.n_chunks:
            log(f"{study.n_chunks - len(todo)} of {study.n_chunks} chunks already done; running {len(todo)}")
        bar = _bar(study.n_chunks, study.n_chunks - len(todo), progress, log)
        # each worker gets its chunk's scenarios, parsed and validated here once, never the source
        tasks = {k: chunk_task(study, k, controllers, batched=batched) for k in todo}
        new = [0]

        def done(k: int, chunk_rows: list[dict[str, Any]]) -> None:
            if getattr(claim, "stopped", None) is not None:  # a signal whose exception was swallowed
                raise KeyboardInterrupt
            chunk_rows = _clean_rows(chunk_rows)
            path = _chunk_path(out, k)
            try:
                atomic_write_text(path, chunk_text(study, k, chunk_rows, designs))
            except OSError as exc:
                raise write_error(path, exc) from None
            rows[k] = chunk_rows
            new[0] += 1
            bar.update(1)

        failed: dict[int, str] = {}
        try:
            if client is not None:
                failed = _run_dask(client, tasks, done)
            elif executor == "serial" or (workers or 2) == 1:
                for k in todo:
                    done(k, run_chunk(tasks[k], k))
            else:
                failed = _run_pool(tasks, workers, done, log, pool)
        except KeyboardInterrupt:
            bar.close()
            raise SweepInterrupted(
                f"interrupted: {len(rows)} of {study.n_chunks} chunks are written in {out / 'chunks'};"
                " run the same command again to resume (only the missing chunks are computed)") from None
        except ParameterError:
            bar.close()
            if not rows:  # refused before any result: leave nothing behind
                _remove_run(out, created)
            raise
        bar.close()
    if failed:
        raise ChunkFailed(f"{len(failed)} chunk(s) failed on every try: "
                          + "; ".join(f"chunk {k}: {why}" for k, why in sorted(failed.items()))
                          + f". The {study.n_chunks - len(failed)} finished chunks are kept; rerun to retry.")
    return _assemble(study, out, [r for k in range(study.n_chunks) for r in rows[k]], prov, log, claim)


def _clean_stale_chunks(out: Path) -> None:
    """Temporary chunk files a killed run left (this run holds the folder: nobody else writes them)."""
    from suspension.outputs import TMP_PREFIX

    for p in (out / "chunks").glob(f"{TMP_PREFIX}*"):
        p.unlink(missing_ok=True)


def max_workers() -> int:
    """The most worker processes a sweep may ask for here: :data:`WORKERS_PER_CORE` per usable core.

    Returns
    -------
    int

    Examples
    --------
    >>> max_workers() >= WORKERS_PER_CORE
    True
    """
    try:
        cores = len(os.sched_getaffinity(0))  # the cores this process may run on (a container's share)
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    return WORKERS_PER_CORE * max(cores, 1)


def check_workers(workers: Any, option: str = "workers") -> int | None:
    """Refuse a number of workers that is not a whole number in 1 .. :func:`max_workers`.

    Parameters
    ----------
    workers : int or None
        ``None``: one per usable core.
    option : str
        Its name in the message (``--workers`` from the CLI).

    Returns
    -------
    int or None
        ``workers``.

    Raises
    ------
    ParameterTypeError
        Not a whole number (a float, a bool, a string), naming the value and the limit.
    ParameterError
        Naming the value and the limit of this machine.

    Examples
    --------
    >>> check_workers(1)
    1
    >>> check_workers(10 ** 6)
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: workers = 1000000: at most ... on this machine (...
    """
    if workers is None:
        return None
    top = max_workers()
    whole = not isinstance(workers, bool) and isinstance(workers, (int, np.integer))
    if not whole or not 1 <= workers <= top:
        error = ParameterError if whole else ParameterTypeError
        raise error(f"{option} = {short_repr(workers)}: at most {top} on this machine ({top // WORKERS_PER_CORE}"
                    f" usable core(s) x {WORKERS_PER_CORE}; a worker is a process of about 0.2 GB), and at least 1;"
                    " a whole number")
    return int(workers)


@contextmanager
def _executor(dask: str | None, timeout_s: float) -> Iterator[Any]:
    if dask is None:
        yield None
        return
    with _dask_client(dask, timeout_s) as client:
        yield client


def _remove_run(out: Path, created: bool) -> None:
    import shutil

    (out / "study.json").unlink(missing_ok=True)
    chunks = out / "chunks"
    if chunks.is_dir() and not any(chunks.iterdir()):
        chunks.rmdir()
    if created:
        shutil.rmtree(out, ignore_errors=True)


def _done_chunks(study: Study, out: Path, log: Callable[[str], None],
                 designs: dict[str, str | None] | None = None) -> dict[int, list[dict[str, Any]]]:
    """The chunks already on disk that are this study's and validate; the others are logged and
    will be redone (each is checked against its :func:`chunk_key`, with or without ``study.json``)."""
    rows: dict[int, list[dict[str, Any]]] = {}
    for k in range(study.n_chunks):
        path = _chunk_path(out, k)
        if not os.path.lexists(path):
            continue
        try:
            rows[k] = read_chunk(study, k, read_input(path, "chunk").decode("utf-8"), designs)
        except (ChunkInvalid, ParameterError, UnicodeDecodeError) as exc:
            log(f"{path}: {exc}; redoing chunk {k}")
    return rows


class _LineProgress:
    """Progress for a log: one line per update, at most every ``PROGRESS_EVERY_S``, and the last."""

    def __init__(self, total: int, initial: int, log: Callable[[str], None]) -> None:
        self.total, self.n, self.log = total, initial, log
        self.start = self.last = time.perf_counter()

    def update(self, k: int = 1) -> None:
        self.n += k
        now = time.perf_counter()
        if now - self.last >= PROGRESS_EVERY_S or self.n == self.total:
            self.last = now
            self.log(f"sweep: {self.n}/{self.total} chunks ({100 * self.n // max(self.total, 1)}%),"
                     f" {now - self.start:.0f} s")

    def close(self) -> None:
        return None


class _NoProgress:
    def update(self, k: int = 1) -> None:
        return None

    def close(self) -> None:
        return None


def _bar(total: int, initial: int, enabled: bool, log: Callable[[str], None]):
    if not enabled:
        return _NoProgress()
    if not sys.stderr.isatty():  # a log file or a pipe: lines, never carriage returns
        return _LineProgress(total, initial, log)
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="chunk", file=sys.stderr, desc="sweep", dynamic_ncols=True)


def _init_worker(parent: int | None = None) -> None:
    """A pool worker's start: Ctrl-C is the parent's to handle, once; and the worker dies with its
    parent (a killed sweep takes its workers with it instead of leaving them computing)."""
    import signal
    import threading

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if parent is None:
        return
    try:  # Linux: the kernel sends SIGKILL when the parent dies
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:  # the parent died before that took hold
        os._exit(1)

    def watch() -> None:  # elsewhere, and as a second line: poll the parent
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="parent-watch").start()


def _warm_worker() -> None:
    """A worker's first job: import the drivers and load the compiled kernels from numba's cache."""
    from suspension.model.params import VehicleParams
    from suspension.model.road import BumpRoad
    from suspension.simulation.run import simulate_fused

    simulate_fused(VehicleParams(), BumpRoad(0.0), None, (None, None, "ideal"), duration_s=0.002, record=False,
                   metrics=True, wk_sos=np.zeros((1, 6)))


def _start_pool(workers: int | None) -> Any:
    """A process pool of ``workers`` spawned workers, each already warming up."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    n = workers or max_workers() // WORKERS_PER_CORE
    ctx = mp.get_context("spawn")  # no forked copies of solver or BLAS state
    pool = ProcessPoolExecutor(max_workers=n, mp_context=ctx, initializer=_init_worker, initargs=(os.getpid(),))
    for _ in range(n):
        pool.submit(_warm_worker)
    return pool


def _run_pool(tasks, workers, done, log, pool=None) -> dict[int, str]:
    from concurrent.futures import as_completed
    from concurrent.futures.process import BrokenProcessPool

    pending = list(tasks)
    failed: dict[int, str] = {}
    for attempt in range(RETRIES + 1):
        if not pending:
            break
        broken: list[int] = []
        if pool is None:
            pool = _start_pool(workers)
        try:
            futs = {pool.submit(run_chunk, tasks[k], k): k for k in pending}
            for fut in as_completed(futs):
                k = futs[fut]
                try:
                    chunk_rows = fut.result()
                except BrokenProcessPool:
                    broken.append(k)
                    failed[k] = "a worker died"
                    continue
                except ParameterError:
                    raise  # a bad study is the user's to fix, not a chunk to retry
                except Exception as exc:  # noqa: BLE001 - reported with the chunk, never silently
                    broken.append(k)
                    failed[k] = f"{type(exc).__name__}: {exc}"
                    continue
                done(k, chunk_rows)  # a chunk that cannot be written stops the sweep: it is not retried
        except BaseException:
            # Interrupted or refused: stop the workers now rather than wait for their chunks.
            _stop_pool(pool)
            raise
        pool.shutdown(wait=True)
        pool = None  # a retry starts a fresh pool
        for k in set(pending) - set(broken):
            failed.pop(k, None)
        if broken and attempt < RETRIES:
            log(f"retrying {len(broken)} chunk(s) after a failure ({', '.join(map(str, sorted(broken)))})")
        pending = sorted(broken)
    return {k: failed[k] for k in pending}


def _stop_pool(pool: Any) -> None:
    """Stop a pool's workers now (terminate, then reap them) rather than wait for their chunks."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        proc.join(timeout=5.0)
        if proc.is_alive():
            proc.kill()


def _run_dask(client, tasks, done) -> dict[int, str]:
    from distributed import as_completed

    failed: dict[int, str] = {}
    futs = {client.submit(run_chunk, task, k, retries=RETRIES, pure=False): k for k, task in tasks.items()}
    for fut in as_completed(list(futs)):
        k = futs[fut]
        try:
            chunk_rows = fut.result()
        except ParameterError:
            raise
        except Exception as exc:  # noqa: BLE001
            failed[k] = f"{type(exc).__name__}: {exc}"
            continue
        done(k, chunk_rows)
    return failed


def _assemble(study: Study, out: Path, rows: list[dict[str, Any]], prov: dict[str, Any],
              log: Callable[[str], None] | None = None, claim: Any = None) -> Path:
    failed = [r for r in rows if r.get("status", "ok") != "ok"]
    if failed and log is not None:  # kept as rows with a status and no numbers; the sweep goes on
        log(f"note: {len(failed)} of {len(rows)} scenarios did not finish (status column, empty metrics);"
            f" first: scenario {failed[0]['scenario']}: {failed[0]['status']}")
    from suspension.simulation.names import metric_table

    seen = list(dict.fromkeys(k for r in rows for k in r))  # every column any row has, first-seen order
    # the inputs and status first, then the metrics in metrics.json's order (chunks through other
    # inner loops add their metrics), then the derived column
    table = metric_table()
    keys = ([k for k in seen if k not in table and k != "peak_deflection_ratio_max"]
            + [k for k in table if k in set(seen)] + [k for k in seen if k == "peak_deflection_ratio_max"])
    # the table, its parquet twin and the plot are one set: all of them reach the folder or none
    with (claim_output(out, sweep=True) if claim is None else _same(claim)) as held, \
            held.writing(keep=("study.json", "chunks"), tail="the table was not written; the chunks are kept:"
                         " free some space and run the same command again") as tmp:
        # a failed scenario's metric (None or NaN) is an empty cell, never 'nan'
        write_table(tmp / "results.csv", rows, columns=keys)
        _write_parquet(rows, keys, tmp / "results.parquet", prov)
        _summary_plot(study, rows, tmp / "summary.png", prov.get("design_by_controller"),
                      config_file=prov.get("config_file"))
    return out / "results.csv"



@contextmanager
def _same(claim: Any) -> Iterator[Any]:
    yield claim


def _write_parquet(rows, keys, path: Path, prov: dict[str, Any]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    from suspension.outputs import file_mode

    cols = {}
    units = table_units(keys)
    for k in keys:
        vals = [r.get(k) for r in rows]
        vals = [None if isinstance(v, float) and not math.isfinite(v) else v for v in vals]
        present = [v for v in vals if v is not None]
        if present and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
            is_float = any(isinstance(v, float) for v in present)
            cols[k] = pa.array([None if v is None else (float(v) if is_float else v) for v in vals],
                               type=pa.float64() if is_float else pa.int64())
        else:
            cols[k] = pa.array([None if v is None else str(v) for v in vals], type=pa.string())
    schema = pa.schema([pa.field(k, a.type, metadata={"unit": units[k]} if k in units else None)
                        for k, a in cols.items()],
                       metadata={"suspension_provenance": to_json(prov, indent=None),
                                 "suspension_units": to_json(units, indent=None)})
    table = pa.table(list(cols.values()), schema=schema)
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        pq.write_table(table, tmp)
        os.chmod(tmp, file_mode())
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        exc.filename = exc.filename or str(path)  # pyarrow's write errors name no file: this is the one
        raise


#: The swept names that pick the system of a row (one line each in summary.png), not an axis.
_SERIES_KEYS = ("controller", "inner", "preset", "design", "label")
#: The metrics of summary.png: (column, axis label).
SUMMARY_METRICS = (("rms_body_accel_FR", "RMS FR body acceleration (m/s²)"),
                   ("peak_deflection_ratio_max", "peak |deflection| / rattle limit"))


def _fixed_text(study: Study, rows: Sequence[Mapping[str, Any]], designs: Mapping[str, Any] | None) -> str:
    """The study's road, inner loop and design as a title says them: the fixed values, "swept" for an axis."""
    def value(name: str) -> str:
        vals = list(dict.fromkeys(str(r.get(f"in.{name}")) for r in rows if f"in.{name}" in r))
        return vals[0] if len(vals) == 1 else "swept" if vals else "-"

    road_keys = sorted({k[len("in.road."):] for r in rows for k in r if k.startswith("in.road.")} - {"kind"})
    road = value("road.kind")
    bits = [f"{k} {value(f'road.{k}')}" for k in road_keys]
    if "speed_mps" not in road_keys and rows and value("road.kind") != "swept":  # the road's own speed, said too
        from suspension.studies.study import make_road

        spec = {k[len("in.road."):]: v for k, v in rows[0].items() if k.startswith("in.road.")}
        try:
            bits.append(f"speed_mps {make_road(spec).speed_mps:g} (the road's own)")
        except (ParameterError, KeyError, TypeError, ValueError):  # a row the road refuses has no speed to say
            pass
    out = [f"road {road}" + (f" ({', '.join(bits)})" if bits else ""), f"inner loop {value('inner')}"]
    if any(f"in.{k}" in r for r in rows for k in ("preset", "design")):
        for k in ("preset", "design"):
            if any(f"in.{k}" in r for r in rows):
                out.append(f"{k} {value(k)}")
    else:
        recs = {n: (r.get("preset") if isinstance(r, Mapping) else r) for n, r in (designs or {}).items()}
        out.append("design " + (", ".join(f"{n}: {v}" for n, v in recs.items()) if recs else "none (no design"
                                " controller)"))
    return "; ".join(out)


def _zipped_axes(study: Study, axes_names: Sequence[str]) -> dict[str, tuple[str, ...]]:
    """The study's zipped axes among ``axes_names``: their key (``"a+b"``) -> the names they join."""
    out = {}
    for key in (study.source.get("parameters") or {}):
        names = tuple(n.strip() for n in str(key).split(ZIP_SEPARATOR))
        if len(names) > 1 and all(n in axes_names for n in names):
            out[str(key)] = names
    return out


def _wrap_title(text: str, fig_width_in: float, fontsize: float) -> str:
    """``text`` wrapped line by line to the figure's width, so no end of it is cut off."""
    import textwrap

    width = max(30, int(fig_width_in * 72 / (0.55 * fontsize)) - 6)
    return "\n".join(textwrap.fill(line, width) for line in text.split("\n"))


def _summary_plot(study: Study, rows, path: Path, designs: Mapping[str, Any] | None = None,
                  config_file: str | None = None) -> None:
    """``summary.png``: a grid study's metrics against each of its axes (a column of panels per axis;
    a zipped axis is one column), or a Monte Carlo study's histograms; the title names the road, the
    inner loop and the design.

    In the column of axis x, each system's line is the metric along x with every other axis held at its
    middle value; the band around it is the range over all the other axes' values. Each controller has
    its colour; each preset/design (of a controller that takes one) its marker and line style.
    ``designs``: controller -> its design record (``outputs.design_record``) or preset name.
    """
    from suspension.analysis.plots import config_note, controller_colours, pyplot
    from suspension.outputs import file_mode
    from suspension.registry import DESIGN_RULES

    plt = pyplot()
    rows = [r for r in rows if r.get("status", "ok") == "ok"]  # a diverged scenario has no numbers
    series_keys = [k for k in _SERIES_KEYS if k in study.swept or k == "controller"]
    variant_keys = ("preset", "design")

    def applies(k: str, r: Mapping[str, Any]) -> bool:  # a preset or design means nothing to passive or lqr
        return f"in.{k}" in r and (k not in variant_keys or str(r.get("in.controller")) in DESIGN_RULES)

    def series(r: Mapping[str, Any]) -> str:
        return ", ".join(str(r.get(f"in.{k}")) for k in series_keys if applies(k, r))

    def variant(r: Mapping[str, Any]) -> tuple[str, ...]:
        return tuple(str(r.get(f"in.{k}")) for k in variant_keys if k in series_keys and applies(k, r))

    names = sorted({series(r) for r in rows})
    by_ctrl = controller_colours(sorted({str(r.get("in.controller")) for r in rows}) or ["passive"])
    inner_swept = "inner" in study.swept
    styles = ("-", "--", ":", "-.")
    markers = ("o", "s", "^", "D", "v", "P")
    inners = sorted({str(r.get("in.inner")) for r in rows})
    variants = sorted({variant(r) for r in rows})
    hatches = ("", "//", "..", "xx", "\\\\", "++")
    style: dict[str, tuple[str, str]] = {}  # series -> (line style, marker)
    hatch: dict[str, str] = {}  # series -> the hatch of its histogram
    for r in rows:
        v = variants.index(variant(r))
        ls = styles[inners.index(str(r.get("in.inner"))) % len(styles)] if inner_swept else styles[v % len(styles)]
        style.setdefault(series(r), (ls, markers[v % len(markers)]))
        hatch.setdefault(series(r), hatches[v % len(hatches)])
    axes_names = [n for n in study.swept if n not in _SERIES_KEYS]
    zipped = _zipped_axes(study, axes_names)
    if zipped:  # a zipped axis is one axis: its value is the tuple of its names' values
        joined = {n for names_ in zipped.values() for n in names_}
        axes_names = [n for n in axes_names if n not in joined] + list(zipped)
        rows = [{**r, **{f"in.{k}": tuple(r.get(f"in.{n}") for n in ns) for k, ns in zipped.items()}}
                for r in rows]
    n_failed = sum(1 for r in rows if not all(is_finite_number(r.get(k)) for k, _ in SUMMARY_METRICS))
    grid = study.kind == "grid" and axes_names
    ncols = len(axes_names) if grid else 1
    fig_w = max(6.0, 4.6 * ncols) + 1.0
    fig, axes = plt.subplots(len(SUMMARY_METRICS), ncols, figsize=(fig_w, 8.0), squeeze=False, layout="constrained")
    note = ""
    for m, (key, label) in enumerate(SUMMARY_METRICS):
        for j in range(ncols):
            ax = axes[m, j]
            if not grid:
                for name in names:
                    sel = [r for r in rows if series(r) == name]
                    vals = [r[key] for r in sel if is_finite_number(r.get(key))]
                    if vals:
                        colour = by_ctrl.get(str(sel[0]["in.controller"]))
                        ax.hist(vals, bins=30, alpha=0.55, label=name, color=colour, hatch=hatch[name] or None,
                                ec="white" if hatch[name] else None, lw=0.4)
                ax.set_xlabel(label)
                ax.set_ylabel("scenarios")
            else:
                x = axes_names[j]
                others = [n for n in axes_names if n != x]
                _axis_panel(ax, rows, x, others, key, names, series, by_ctrl, style)
                ax.set_xlabel(" / ".join(zipped[x]) if x in zipped else x, fontsize=9)
                ax.set_ylabel(label if j == 0 else "")
                if m == 0:
                    ax.set_title(f"against {x.replace(ZIP_SEPARATOR, ' + ')}", fontsize=9)
                if m == 0 and j == 0 and len(axes_names) > 1:
                    note = ("line: the other axes at their middle value ("
                            + ", ".join(f"{o} = {_fmt_value(_middle(rows, o))}" for o in axes_names)
                            + "); band: over all their values")
            ax.grid(alpha=0.3)
    handles, texts = axes[0, 0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, texts, loc="outside lower center", ncol=min(4, len(texts)), fontsize=8, frameon=False,
                   title=_wrap_title(note, fig_w, 8) or None, title_fontsize=8)
    title = (f"{study.name}: {len(rows)} scenarios" + (f" ({n_failed} failed: marked x / left out)"
                                                       if n_failed else "")
             + f"\n{_fixed_text(study, rows, designs)}{config_note(config_file)}")
    fig.suptitle(_wrap_title(title, fig_w, 10), fontsize=10)
    tmp = path.with_name(f".{path.name}.tmp.png")
    try:
        fig.savefig(tmp, dpi=100)
        os.chmod(tmp, file_mode())
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        exc.filename = exc.filename or str(path)
        raise
    finally:
        plt.close(fig)


def _fmt_value(v: Any) -> str:
    """An axis value as a tick or note says it: a zipped point as its values joined by "/"."""
    if isinstance(v, tuple):
        return "/".join(f"{e:g}" if isinstance(e, float) else str(e) for e in v)
    return f"{v:g}" if isinstance(v, float) else str(v)


def _sorted_values(vals: list[Any]) -> list[Any]:
    def num(v: Any) -> bool:
        return is_finite_number(v) or (isinstance(v, tuple) and all(is_finite_number(e) for e in v))

    return sorted(vals) if all(num(v) for v in vals) else sorted(vals, key=str)


def _middle(rows: Sequence[Mapping[str, Any]], o: str) -> Any:
    vals = _sorted_values(list(dict.fromkeys(r.get(f"in.{o}") for r in rows if r.get(f"in.{o}") is not None)))
    return vals[(len(vals) - 1) // 2] if vals else None


def _axis_panel(ax: Any, rows: Sequence[Mapping[str, Any]], x: str, others: list[str], key: str, names: list[str],
                series: Callable[[Mapping[str, Any]], str], by_ctrl: Mapping[str, str],
                style: Mapping[str, tuple[str, str]]) -> dict[str, Any]:
    """One summary panel: ``key`` along axis ``x`` per system, the other axes at their middle value (line)
    and over their whole range (band); a point with no finite value is marked x at 0. A zipped axis'
    value is a tuple: drawn at its first value (its index if those repeat), its ticks naming every value."""
    def num(v: Any) -> bool:
        return is_finite_number(v)

    xs = _sorted_values(list(dict.fromkeys(r.get(f"in.{x}") for r in rows if r.get(f"in.{x}") is not None)))
    numeric = all(num(v) for v in xs)
    tup = bool(xs) and all(isinstance(v, tuple) for v in xs)
    first_ok = tup and all(num(v[0]) for v in xs) and len({v[0] for v in xs}) == len(xs)
    pos = {v: (float(v) if numeric else float(v[0]) if first_ok else i) for i, v in enumerate(xs)}
    middle = {o: _middle(rows, o) for o in others}
    for name in names:
        sel = [r for r in rows if series(r) == name]
        ctrl = str(sel[0].get("in.controller"))
        ls, marker = style.get(name, ("-", "o"))
        line_x, line_y, lo, hi, bad = [], [], [], [], []
        for v in xs:
            at = [r for r in sel if r.get(f"in.{x}") == v]
            if not at:
                continue
            good = [float(r[key]) for r in at if num(r.get(key))]
            mid = [float(r[key]) for r in at if num(r.get(key)) and all(r.get(f"in.{o}") == middle[o] for o in others)]
            if len(good) < len(at):
                bad.append(pos[v])
            if good:
                lo.append((pos[v], min(good)))
                hi.append((pos[v], max(good)))
            line_x.append(pos[v])
            line_y.append(mid[0] if mid else np.nan)
        colour = by_ctrl.get(ctrl)
        line, = ax.plot(line_x, line_y, marker=marker, ls=ls, ms=5, label=name, color=colour)
        if others and lo:
            ax.fill_between([p for p, _ in lo], [y for _, y in lo], [y for _, y in hi], color=line.get_color(),
                            alpha=0.15, lw=0)
        if bad:
            ax.plot(bad, [0.0] * len(bad), "x", color=line.get_color(), ms=9, mew=2, label=f"{name}: failed scenarios")
    if not numeric:
        ax.set_xticks(list(pos.values()), [_fmt_value(v) for v in xs], fontsize=8)
    return middle
