"""Run a study: chunks of scenarios on a serial loop, a local process pool or Dask, one tidy table.

Every chunk is computed by :func:`run_chunk` from the study and the chunk's index alone, so the
table is the same whichever executor ran it. The parent process alone writes files: a finished
chunk goes to ``DIR/chunks/chunk-NNNNN.json`` atomically, a rerun skips the chunks already there,
and the table (``results.csv``, ``results.parquet``) and ``summary.png`` are written only when every
chunk is in. A worker that dies takes only its chunk with it: the chunk is retried (twice) and, if
it still fails, reported, with the finished chunks kept.

Within a chunk, scenarios that share controller, inner loop and actuator parameters run as one
batch: on the compiled path (:mod:`suspension.fastpath`, metrics computed on the fly) for a
state-feedback outer loop with a hydraulic inner loop, on the numpy engine otherwise.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .outputs import atomic_write_text
from .params import CORNERS, Config, ParameterError
from .study import Study, parse_study, scenario_config, split_config

__all__ = ["run_chunk", "run_study", "ChunkFailed"]

RETRIES = 2
KILL_ENV = "SUSPENSION_FAULT_KILL_CHUNK"  # fault injection for tests: "<chunk>:<marker file>"


class ChunkFailed(RuntimeError):
    """Chunks that failed on every try; the finished ones are kept for a rerun."""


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
    """The vehicle the controllers are designed for: the study's fixed (not swept) values."""
    fixed = {k: v for k, v in study.scenarios[0].items()
             if k not in study.swept and k.partition(".")[0] in ("vehicle", "actuator", "arc")}
    return split_config(fixed)[0]


def run_chunk(source: dict[str, Any], k: int) -> list[dict[str, Any]]:
    """Rows (inputs and metrics) of chunk ``k`` of the study ``source``: a pure function.

    One row per scenario, always, with a ``status`` column: ``"ok"``, or why the scenario stopped
    (``"diverged at t = ... s: ..."``); a stopped scenario's metric cells are ``None`` (empty).
    """
    from .controllers import make_controller, make_inner
    from .engine import simulate
    from .fastpath import METRIC_KEYS, available, simulate_fast
    from .fuzzy import PDCController
    from .metrics import metrics

    _fault_injection(k)
    study = parse_study(source)
    base = _base_config(study)
    items = study.chunk(k)
    groups: dict[tuple, list[tuple[int, dict[str, Any]]]] = {}
    for idx, s in items:
        cfg, _ = scenario_config(s)
        key = (s["controller"], s["inner"], tuple(cfg.actuator.to_dict().items()), tuple(cfg.arc.to_dict().items()))
        groups.setdefault(key, []).append((idx, s))
    rows: dict[int, dict[str, Any]] = {}
    for (cname, iname, _, _), members in groups.items():
        cfgs_roads = [scenario_config(s) for _, s in members]
        cfg0 = cfgs_roads[0][0]
        vehicles = [c.vehicle for c, _ in cfgs_roads]
        roads = [r for _, r in cfgs_roads]
        inner = make_inner(iname, cfg0)
        if cname == "passive":
            ctrl = PDCController(np.zeros((1, 4, 14)), None, np.inf, rules=np.ones((1, 4)), name="passive")
        else:
            ctrl = make_controller(cname, base)
        fast = available() and isinstance(ctrl, PDCController) and iname != "ideal" and not inner.lag
        if fast:
            run = simulate_fast(vehicles, roads, ctrl, inner, duration_s=study.duration_s, dt_s=study.dt_s,
                                record=False)
            out, status = run["metrics"], run["status"]
        else:
            res = simulate(vehicles, roads, ctrl, inner, duration_s=study.duration_s, dt_s=study.dt_s)
            status = res.status
            out = [metrics(res, i) if st == "ok" else None for i, st in enumerate(status)]
        for (idx, s), m, st in zip(members, out, status, strict=True):
            row = {"scenario": idx, **{f"in.{n}": v for n, v in s.items()}, "engine": "numba" if fast else "numpy",
                   "status": st}
            # the same columns from either engine; a diverged scenario has no numbers, only its status
            row.update({key: None if m is None else m[key] for key in METRIC_KEYS})
            row["peak_deflection_ratio_max"] = (None if m is None else
                                                max(m[f"peak_deflection_ratio_{c}"] for c in CORNERS))
            rows[idx] = row
    return [rows[i] for i, _ in items]


def _chunk_path(out: Path, k: int) -> Path:
    return out / "chunks" / f"chunk-{k:05d}.json"


def run_study(study: Study, out: str | Path, *, executor: str = "process", workers: int | None = None,
              dask: str | None = None, progress: bool = True,
              log: Callable[[str], None] = lambda m: sys.stderr.write(m + "\n")) -> Path:
    """Run every chunk not yet done, then write the table and plots. Returns the CSV path."""
    out = Path(out)
    src = study.source
    h = _study_hash(src)
    meta_path = out / "study.json"
    if meta_path.exists():
        old = json.loads(meta_path.read_text()).get("hash")
        if old != h:
            raise ParameterError(f"--out {str(out)!r}: holds the chunks of another study (hash {old});"
                                 " use a new folder")
    (out / "chunks").mkdir(parents=True, exist_ok=True)
    atomic_write_text(meta_path, json.dumps({"hash": h, "name": study.name, "scenarios": len(study.scenarios),
                                             "chunks": study.n_chunks, "study": src}, indent=1, default=str))
    todo = [k for k in range(study.n_chunks) if not _chunk_path(out, k).exists()]
    if len(todo) < study.n_chunks:
        log(f"{study.n_chunks - len(todo)} of {study.n_chunks} chunks already done; running {len(todo)}")
    bar = _bar(study.n_chunks, study.n_chunks - len(todo), progress)

    def done(k: int, rows: list[dict[str, Any]]) -> None:
        atomic_write_text(_chunk_path(out, k), json.dumps(rows))
        bar.update(1)

    failed: dict[int, str] = {}
    try:
        if dask is not None:
            failed = _run_dask(src, todo, dask, done)
        elif executor == "serial" or (workers or 2) == 1:
            for k in todo:
                done(k, run_chunk(src, k))
        else:
            failed = _run_pool(src, todo, workers, done, log)
    finally:
        bar.close()
    if failed:
        raise ChunkFailed(f"{len(failed)} chunk(s) failed on every try: "
                          + "; ".join(f"chunk {k}: {why}" for k, why in sorted(failed.items()))
                          + f". The {study.n_chunks - len(failed)} finished chunks are kept; rerun to retry.")
    return _assemble(study, out, log)


def _bar(total: int, initial: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="chunk", disable=not enabled, file=sys.stderr,
                desc="sweep", dynamic_ncols=True)


def _run_pool(src, todo, workers, done, log) -> dict[int, str]:
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    pending = list(todo)
    failed: dict[int, str] = {}
    for attempt in range(RETRIES + 1):
        if not pending:
            break
        broken: list[int] = []
        ctx = mp.get_context("spawn")  # no forked copies of solver or BLAS state
        with ProcessPoolExecutor(max_workers=workers or os.cpu_count(), mp_context=ctx) as pool:
            futs = {pool.submit(run_chunk, src, k): k for k in pending}
            for fut in as_completed(futs):
                k = futs[fut]
                try:
                    done(k, fut.result())
                except BrokenProcessPool:
                    broken.append(k)
                    failed[k] = "a worker died"
                except ParameterError:
                    raise  # a bad study is the user's to fix, not a chunk to retry
                except Exception as exc:  # noqa: BLE001 - reported with the chunk, never silently
                    broken.append(k)
                    failed[k] = f"{type(exc).__name__}: {exc}"
        for k in set(pending) - set(broken):
            failed.pop(k, None)
        if broken and attempt < RETRIES:
            log(f"retrying {len(broken)} chunk(s) after a failure ({', '.join(map(str, sorted(broken)))})")
        pending = sorted(broken)
    return {k: failed[k] for k in pending}


def _run_dask(src, todo, address, done) -> dict[int, str]:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ParameterError("--dask needs dask.distributed: pip install 'suspension[studies]'") from None

    cluster = None
    if address == "local":
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
    else:
        client = Client(address, timeout="10s")
    failed: dict[int, str] = {}
    try:
        futs = {client.submit(run_chunk, src, k, retries=RETRIES, pure=False): k for k in todo}
        for fut in as_completed(list(futs)):
            k = futs[fut]
            try:
                done(k, fut.result())
            except Exception as exc:  # noqa: BLE001
                failed[k] = f"{type(exc).__name__}: {exc}"
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return failed


def _assemble(study: Study, out: Path, log: Callable[[str], None] | None = None) -> Path:
    rows: list[dict[str, Any]] = []
    for k in range(study.n_chunks):
        rows += json.loads(_chunk_path(out, k).read_text())
    failed = [r for r in rows if r.get("status", "ok") != "ok"]
    if failed and log is not None:  # kept as rows with a status and no numbers; the sweep goes on
        log(f"note: {len(failed)} of {len(rows)} scenarios did not finish (status column, empty metrics);"
            f" first: scenario {failed[0]['scenario']}: {failed[0]['status']}")
    keys = list(rows[0])
    lines = [",".join(keys)]
    for r in rows:
        lines.append(",".join(_cell(r.get(k)) for k in keys))
    csv_path = out / "results.csv"
    atomic_write_text(csv_path, "\n".join(lines) + "\n")
    _write_parquet(rows, keys, out / "results.parquet")
    _summary_plot(study, rows, out / "summary.png")
    return csv_path


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    s = str(v)
    return f'"{s}"' if "," in s else s


def _write_parquet(rows, keys, path: Path) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    cols = {}
    for k in keys:
        vals = [r.get(k) for r in rows]
        if all(v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)) for v in vals) and any(
                v is not None for v in vals):  # None: a diverged scenario's empty cell
            cols[k] = pa.array([float(v) if isinstance(v, float) else v for v in vals])
        else:
            cols[k] = pa.array([None if v is None else str(v) for v in vals], type=pa.string())
    tmp = path.with_name(f".{path.name}.tmp")
    pq.write_table(pa.table(cols), tmp)
    os.replace(tmp, path)


def _summary_plot(study: Study, rows, path: Path) -> None:
    from .plots import _plt

    plt = _plt()
    rows = [r for r in rows if r.get("status", "ok") == "ok"]  # a diverged scenario has no numbers
    metrics_shown = (("rms_body_accel_FR", "RMS FR body acceleration (m/s²)"),
                     ("peak_deflection_ratio_max", "peak |deflection| / rattle limit"))
    ctrls = sorted({r["in.controller"] for r in rows})
    numeric = [n for n in study.swept if n not in ("controller", "inner")
               and all(isinstance(r[f"in.{n}"], (int, float)) for r in rows)]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, (key, label) in zip(axes, metrics_shown, strict=True):
        for c in ctrls:
            sel = [r for r in rows if r["in.controller"] == c]
            if study.kind == "grid" and numeric:
                x = numeric[0]
                xs = sorted({r[f"in.{x}"] for r in sel})
                ys = [np.mean([r[key] for r in sel if r[f"in.{x}"] == v]) for v in xs]
                ax.plot(xs, ys, "o-", label=c)
                ax.set_xlabel(x + (" (mean over the other axes)" if len(study.swept) > 2 else ""))
            else:
                ax.hist([r[key] for r in sel], bins=30, alpha=0.6, label=c)
                ax.set_xlabel(label)
        ax.set_ylabel(label if study.kind == "grid" and numeric else "scenarios")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"{study.name}: {len(rows)} scenarios")
    fig.tight_layout()
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    os.replace(tmp, path)
