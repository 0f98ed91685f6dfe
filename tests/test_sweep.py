"""Studies: expansion and refusals, executors giving one table, resume, a worker dying."""

import json
import re
import subprocess
import sys

import pytest

from shared import design_cache_dir
from suspension.exceptions import ParameterError
from suspension.studies.study import load_study, parse_study
from suspension.studies.sweep import KILL_ENV, run_study

STUDY = """
[study]
name = "t"
kind = "grid"
duration_s = 0.6
chunk_size = 2

[parameters]
controller = ["passive", "lqr", "backstepping"]
inner = "arc"
"road.kind" = "bump"
"road.height_m" = [0.03, 0.1]
"vehicle.sprung_mass_kg" = 1400.0
"""


@pytest.fixture(autouse=True)
def _cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("SUSPENSION_CACHE", str(design_cache_dir(tmp_path_factory)))


@pytest.fixture
def study(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(STUDY)
    return load_study(p)


def test_grid_and_montecarlo_expansion():
    import tomllib

    s = parse_study(tomllib.loads(STUDY))
    assert len(s.scenarios) == 6 and s.n_chunks == 3 and set(s.swept) == {"controller", "road.height_m"}
    mc = {"study": {"name": "mass study", "kind": "montecarlo", "samples": 50, "seed": 3},
          "parameters": {"vehicle.sprung_mass_kg": {"uniform": [1200, 1500]}, "road.height_m": 0.05,
                         "controller": ["passive", "lqr"]}}
    a, b = parse_study(mc), parse_study(mc)
    assert a.scenarios == b.scenarios and len(a.scenarios) == 50  # seeded: reproducible
    masses = [x["vehicle.sprung_mass_kg"] for x in a.scenarios]
    assert 1200 <= min(masses) and max(masses) <= 1500 and len(set(masses)) == 50
    assert a.name == "mass study"  # the file's name, not a drawn parameter's


@pytest.mark.parametrize("params,study_head,needle", [
    ({"vehicle.mass": 1.0, "road.height_m": 0.05}, {}, "vehicle.mass: unknown parameter"),
    ({"road.height_m": []}, {}, "empty range"),
    ({"road.height_m": 0.05, "vehicle.sprung_mass_kg": {"uniform": [1500, 1200]}},
     {"kind": "montecarlo", "samples": 5}, "empty range"),
    ({"road.height_m": 0.05, "vehicle.sprung_mass_kg": {"uniform": [1200, 1500]}},
     {"kind": "montecarlo", "samples": 0}, "study.samples"),
    ({"road.height_m": 0.05, "vehicle.sprung_mass_kg": [1300.0, -5.0]}, {}, "vehicle.sprung_mass_kg = -5.0"),
    ({"road.height_m": 0.05}, {"chunk_size": 0}, "study.chunk_size"),
])
def test_bad_study_refused(params, study_head, needle):
    with pytest.raises(ParameterError, match=needle.replace("[", r"\[").replace(".", r"\.")):
        parse_study({"study": study_head, "parameters": params})


def test_bad_study_cli_one_line_nothing_written(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('[parameters]\n"road.height_m" = 0.05\n"vehicle.sprung_mass_kg" = [1300.0, nan]\n')
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "suspension.cli", "sweep", str(p), "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "vehicle.sprung_mass_kg" in r.stderr and not out.exists()


def test_serial_pool_and_dask_give_one_table(study, tmp_path):
    serial = run_study(study, tmp_path / "serial", executor="serial", progress=False).read_bytes()
    pool = run_study(study, tmp_path / "pool", workers=2, progress=False).read_bytes()
    assert pool == serial
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:  # a scheduler on loopback, as --dask ADDRESS
        dask = run_study(study, tmp_path / "dask", dask=cluster.scheduler_address, progress=False).read_bytes()
    assert dask == serial
    assert run_study(study, tmp_path / "dask-local", dask="local", progress=False).read_bytes() == serial
    lines = serial.decode().splitlines()
    assert len(lines) == 7 and lines[0].startswith("scenario,in.controller")
    import pyarrow.parquet as pq

    t = pq.read_table(tmp_path / "serial" / "results.parquet")
    assert t.num_rows == 6 and "rms_body_accel_FR" in t.column_names


def test_batch_in_a_chunk_equals_single_runs(study):
    from suspension.registry import make_controller, make_inner
    from suspension.simulation.engine import simulate
    from suspension.simulation.fastpath import simulate_fast
    from suspension.studies.study import scenario_config, split_config
    from suspension.studies.sweep import run_chunk

    rows = run_chunk(study.source, 1)  # lqr at both heights: one batch of two on the compiled path
    for row in rows:
        s = study.scenarios[row["scenario"]]
        cfg, road = scenario_config(s)
        base, _ = split_config({"vehicle.sprung_mass_kg": 1400.0})
        ctrl, inner = make_controller(s["controller"], base), make_inner("arc", cfg)
        single = simulate_fast(cfg.vehicle, road, ctrl, inner, duration_s=0.6, record=False)["metrics"][0]
        assert row["rms_body_accel_FR"] == pytest.approx(single["rms_body_accel_FR"], rel=1e-12)
        ref = simulate(cfg.vehicle, road, ctrl, inner, duration_s=0.6)
        assert row["peak_deflection_FR"] == pytest.approx(abs(ref["deflection"][:, 0, 0]).max(), rel=1e-9)


def test_a_finished_study_with_design_rows_is_not_recomputed(tmp_path):
    """A sweep run again into its finished folder keeps every chunk, design controllers' rows (their
    design_certified_for_plant column true or false) among them: nothing is redone."""
    p = tmp_path / "d.toml"
    p.write_text('[study]\nname = "designs"\nduration_s = 0.2\nchunk_size = 1\n[parameters]\n'
                 'controller = ["fuzzy-hinf", "passive"]\n"vehicle.sprung_mass_kg" = 1300.0\n'
                 '"road.kind" = "bump"\n"road.height_m" = 0.03\n')
    out = tmp_path / "out"
    first = run_study(load_study(p), out, executor="serial", progress=False).read_bytes()
    rows = json.loads((out / "chunks" / "chunk-00000.json").read_text())["rows"]
    assert rows[0]["design_certified_for_plant"] is True
    stamps = {c.name: c.stat().st_mtime_ns for c in (out / "chunks").iterdir()}
    logs = []
    again = run_study(load_study(p), out, executor="serial", progress=False, log=logs.append).read_bytes()
    assert again == first
    assert not any("redoing" in line for line in logs), logs
    assert {c.name: c.stat().st_mtime_ns for c in (out / "chunks").iterdir()} == stamps


def test_worker_killed_mid_study_is_retried(study, tmp_path, monkeypatch):
    ref = run_study(study, tmp_path / "ref", executor="serial", progress=False).read_bytes()
    monkeypatch.setenv(KILL_ENV, f"1:{tmp_path / 'killed'}")
    got = run_study(study, tmp_path / "k", workers=2, progress=False).read_bytes()
    assert (tmp_path / "killed").exists()  # the worker did die
    assert got == ref


def test_interrupted_study_resumes(study, tmp_path):
    out = tmp_path / "r"
    first = run_study(study, out, executor="serial", progress=False).read_bytes()
    (out / "chunks" / "chunk-00002.json").unlink()  # as if interrupted before the last chunk
    (out / "results.csv").unlink()
    logs = []
    again = run_study(study, out, executor="serial", progress=False, log=logs.append).read_bytes()
    assert again == first and "2 of 3 chunks already done" in logs[0]
    other = tmp_path / "other.toml"
    other.write_text(STUDY.replace("0.03", "0.04"))
    with pytest.raises(ParameterError, match="another study"):
        run_study(load_study(other), out, executor="serial", progress=False)


# ------------------------------------------------------------------ issue 9: checks, chunks, provenance
def _toml(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


TINY = """
[study]
name = "tiny"
kind = "montecarlo"
samples = 4
seed = 2
duration_s = 0.3
chunk_size = 2

[parameters]
controller = "passive"
inner = "ideal"
"road.height_m" = {uniform = [0.02, 0.06]}
"""


@pytest.mark.parametrize("text,needle", [
    ('study = 5\n[parameters]\n"road.height_m" = 0.05\n', "study = 5: must be a table"),
    ('parameters = 5\n', "parameters = 5: must be a table"),
    ('[study]\nname = 5\n[parameters]\n"road.height_m" = 0.05\n', "study.name = 5: must be a string"),
    ('[study]\nkind = "montecarlo"\nsamples = 2\nseed = -1\n[parameters]\n"road.height_m" = 0.05\n',
     "study.seed = -1"),
    ('[parameters]\n"road.height_m" = 1979-05-27\n', "must be a string, a number or true/false"),
    ('[parameters]\n"road.height_m" = [[0.1]]\n', "must be a string, a number or true/false"),
    ('[study]\nkind = "montecarlo"\nsamples = 2\n[parameters]\n"road.height_m" = {choice = "abc"}\n',
     "choice = 'abc': must be a list"),
    ('[study]\ndt_s = 0.005\n[parameters]\n"road.height_m" = 0.05\n', "study.dt_s = 0.005: the ISO 2631-1"),
    ('[study]\nduration_s = 1e7\n[parameters]\n"road.height_m" = 0.05\n', "steps per scenario: the limit"),
    ('[study]\ndt_s = 1e-9\n[parameters]\n"road.height_m" = 0.05\n', "steps per scenario: the limit"),
    ('[study]\ndt_s = 0.004\nduration_s = 0.001\n[parameters]\n"road.height_m" = 0.05\n', "must not exceed"),
    ('[study]\nkind = "montecarlo"\nsamples = 1000000000\n[parameters]\n"road.height_m" = 0.05\n',
     "1e+09 scenarios: the limit is 1,000,000"),
])
def test_study_shape_and_size_errors_are_one_line(tmp_path, text, needle):
    with pytest.raises(ParameterError) as e:
        load_study(_toml(tmp_path, text))
    assert needle in str(e.value) and "\n" not in str(e.value)


def test_non_utf8_study_is_one_line(tmp_path):
    p = tmp_path / "s.toml"
    p.write_bytes(b'[study]\nname = "\xe9t\xe9"\n')
    with pytest.raises(ParameterError, match="study file .*not UTF-8 text"):
        load_study(p)


def test_huge_grid_refused_before_expanding(monkeypatch):
    import time

    import suspension.studies.study as st

    fields = ["sprung_mass_kg", "pitch_inertia_kgm2", "roll_inertia_kgm2", "a_m", "b_m", "c_m", "d_m",
              "spring_front_npm", "spring_rear_npm"]
    params = {"road.height_m": 0.05, **{f"vehicle.{f}": [1.0 + i for i in range(10)] for f in fields}}
    t = time.perf_counter()
    with pytest.raises(ParameterError, match=r"= 1e\+09 scenarios: the limit .* about [\d,.]+ GB of memory"):
        parse_study({"parameters": params})  # 1e9 scenarios: refused from the axis lengths
    assert time.perf_counter() - t < 1.0
    monkeypatch.setattr(st, "MAX_SCENARIOS", 100)  # the check, at a size that could be expanded
    with pytest.raises(ParameterError, match=r"10 \(road.height_m\) x 20 \(controller\) = 200 scenarios"):
        parse_study({"parameters": {"road.height_m": [0.01 * i for i in range(1, 11)],
                                    "controller": ["passive", "lqr"] * 10}})


@pytest.mark.parametrize("address", ["localhost:8786", "tcp://host", "tcp://h:99999", "", "tcp:// h:1",
                                     "tcp://h:0"])
def test_dask_address_syntax(address):
    from suspension.studies.sweep import check_dask_address

    with pytest.raises(ParameterError, match="--dask = .*'local' .* scheme://host:port"):
        check_dask_address(address)


def test_unreachable_scheduler_refused_before_writing(study, tmp_path):
    out = tmp_path / "out"
    with pytest.raises(ParameterError, match=r"cannot reach the Dask scheduler at tcp://127.0.0.1:1: "):
        run_study(study, out, dask="tcp://127.0.0.1:1", dask_timeout_s=1.0, progress=False)
    assert not out.exists()


def test_refused_in_a_chunk_leaves_nothing(study, tmp_path, monkeypatch):
    import suspension.studies.sweep as sw

    def refuse(src, k):
        raise ParameterError("study: scenario 0: refused by the engine")

    monkeypatch.setattr(sw, "run_chunk", refuse)
    out = tmp_path / "out"
    with pytest.raises(ParameterError, match="refused by the engine"):
        run_study(study, out, executor="serial", progress=False)
    assert not out.exists()
    out.mkdir()  # an existing (empty) folder is left as it was found
    with pytest.raises(ParameterError):
        run_study(study, out, executor="serial", progress=False)
    assert list(out.iterdir()) == []


def test_invalid_chunks_are_redone(study, tmp_path):
    out = tmp_path / "r"
    ref = run_study(study, out, executor="serial", progress=False).read_bytes()
    chunks = [out / "chunks" / f"chunk-0000{k}.json" for k in range(3)]
    good = [c.read_text() for c in chunks]
    for bad in (["\x00{corrupt", "", good[2][: len(good[2]) // 2]],  # corrupt, emptied, truncated
                [good[0], good[0], "[]"],  # another chunk's rows; no rows
                [good[0].replace('"scenario": 0', '"scenario": 7'), "{}", good[2].replace(
                    '"rms_body_accel_FR"', '"other"')]):
        for c, text in zip(chunks, bad, strict=True):
            c.write_text(text)
        (out / "results.csv").unlink()
        logs = []
        again = run_study(study, out, executor="serial", progress=False, log=logs.append).read_bytes()
        assert again == ref  # every row, the same table as the uninterrupted run
        redone = [m for m in logs if "redoing chunk" in m]
        assert len(redone) == sum(t != g for t, g in zip(bad, good, strict=True)), logs


def test_nan_and_none_metrics_keep_their_rows(tmp_path, monkeypatch):
    import json
    import math

    import pyarrow.parquet as pq

    import suspension.studies.sweep as sw

    real = sw.run_chunk

    def failing(src, k):  # the engine's failed scenarios: NaN or None metrics
        rows = real(src, k)
        for r, bad in zip(rows, (float("nan"), None), strict=True):
            if k == 0 or bad is None:
                r.update({c: bad for c in r if not c.startswith("in.") and c not in ("scenario", "engine")})
        return rows

    monkeypatch.setattr(sw, "run_chunk", failing)
    study = load_study(_toml(tmp_path, TINY))
    out = tmp_path / "out"
    csv_path = run_study(study, out, executor="serial", progress=False)
    lines = csv_path.read_text().splitlines()
    header = lines[0].split(",")
    col = header.index("rms_body_accel_FR")
    assert len(lines) == 5 and "nan" not in csv_path.read_text().lower()
    cells = [line.split(",")[col] for line in lines[1:]]
    assert cells[0] == "" and cells[1] == "" and cells[3] == "" and float(cells[2]) > 0
    json.loads((out / "chunks" / "chunk-00000.json").read_text(), parse_constant=lambda c: 1 / 0)  # strict
    t = pq.read_table(out / "results.parquet")
    assert str(t.schema.field("rms_body_accel_FR").type) == "double"
    assert t.column("rms_body_accel_FR").null_count == 3 and t.num_rows == 4
    assert (out / "summary.png").stat().st_size > 5000
    monkeypatch.setattr(sw, "run_chunk", real)
    assert run_study(study, out, executor="serial", progress=False).read_text() == csv_path.read_text()
    grid = parse_study({"parameters": {"road.height_m": [0.02, 0.05]}})
    rows = [{"in.controller": "passive", "in.road.height_m": h, "rms_body_accel_FR": v,
             "peak_deflection_ratio_max": v} for h, v in ((0.02, None), (0.05, math.nan))]
    sw._summary_plot(grid, rows, tmp_path / "grid.png")  # a grid with every point failed still plots
    assert (tmp_path / "grid.png").exists()


def test_interrupt_says_what_is_kept_and_rerun_resumes(tmp_path, monkeypatch, capsys):
    import suspension.studies.sweep as sw
    from suspension.cli import main

    real = sw.run_chunk

    def interrupted(src, k):
        if k == 1:
            raise KeyboardInterrupt
        return real(src, k)

    monkeypatch.setattr(sw, "run_chunk", interrupted)
    p = _toml(tmp_path, TINY.replace("samples = 4", "samples = 6"))
    out = tmp_path / "out"
    assert main(["sweep", str(p), "--out", str(out), "--workers", "1", "--no-progress"]) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "interrupted: 1 of 3 chunks are written in" in err[0], err
    assert "run the same command again to resume" in err[0]
    monkeypatch.setattr(sw, "run_chunk", real)
    assert main(["sweep", str(p), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    assert "1 of 3 chunks already done" in capsys.readouterr().err


def test_sweep_cli_files_modes_provenance_and_log_progress(tmp_path):
    import json
    import os
    import stat
    from importlib.metadata import version

    import pyarrow.parquet as pq

    p = _toml(tmp_path, TINY)
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "suspension.cli", "sweep", str(p), "--out", str(out), "--workers",
                        "1"], capture_output=True, text=True, umask=0o027)  # stderr is a pipe, not a terminal
    assert r.returncode == 0, r.stderr
    assert "\r" not in r.stderr and "sweep: 2/2 chunks (100%)" in r.stderr
    modes = {str(f.relative_to(out)): stat.S_IMODE(f.stat().st_mode) for f in [out, *out.rglob("*")]
             if f.name[0] != "."}  # the run's record .suspension-run.json aside
    assert modes == {".": 0o750, "chunks": 0o750, "chunks/chunk-00000.json": 0o640,
                     "chunks/chunk-00001.json": 0o640, "study.json": 0o640, "results.csv": 0o640,
                     "results.parquet": 0o640, "summary.png": 0o640}
    meta = json.loads((out / "study.json").read_text())
    prov = meta["provenance"]
    assert prov["suspension_version"] == version("suspension") and prov["argv"][0] == "sweep"
    assert prov["config"]["vehicle"]["sprung_mass_kg"] == 1300.0 and prov["dt_s"] == 0.001
    assert prov["duration_s"] == 0.3 and prov["controller"] == ["passive"] and "engine" in prov
    md = pq.read_schema(out / "results.parquet").metadata
    assert json.loads(md[b"suspension_provenance"]) == prov
    assert os.path.exists(out / "summary.png")


@pytest.mark.parametrize("param,values,needle", [
    ("vehicle.tyre_front_npm", [190000.0, 1.9e9], "RK4's stability limit"),  # the step is too coarse
    ("road.length_m", [100.0, 20.0], "length_m = 20 m long"),  # the road ends before the run does
])
def test_a_scenario_the_engine_would_refuse_is_refused_at_load(tmp_path, param, values, needle):
    src = {"study": {"duration_s": 5.0}, "research": {"allow_implausible": True},  # a 1.9 GN/m tyre
           "parameters": {"controller": "passive", "road.kind": "iso8608" if param.startswith("road") else "mild",
                          param: values}}
    with pytest.raises(ParameterError, match=f"scenario 1: .*{re.escape(needle)}"):
        parse_study(src)
    study = tmp_path / "s.toml"
    study.write_text("[study]\nduration_s = 5.0\n[research]\nallow_implausible = true\n"
                     "[parameters]\ncontroller = 'passive'\n"
                     f"'road.kind' = '{src['parameters']['road.kind']}'\n'{param}' = {values}\n")
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "suspension.cli", "sweep", str(study), "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 2 and needle in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not out.exists()


# ------------------------------------------------------------------ issue 10: a chunk is one compiled call
MIXED = """
[study]
name = "mixed"
kind = "montecarlo"
samples = 8
seed = 4
duration_s = 0.4
chunk_size = 8

[parameters]
controller = ["passive", "lqr", "backstepping"]
inner = ["arc", "ideal", "backstepping"]
"road.kind" = "iso8608"
"road.road_class" = "C"
"road.seed" = {choice = [0, 1]}
"road.length_m" = 50.0
"vehicle.sprung_mass_kg" = {uniform = [1200, 1500]}
"actuator.theta" = {uniform = [3.0e11, 4.5e11]}
"arc.c1" = {uniform = [40.0, 60.0]}
"""


def test_batched_chunk_equals_each_scenario_alone(tmp_path):
    """Mixed controllers, inner loops, vehicles, thetas and ARC gains in one chunk: every row equals,
    to the last bit, the scenario run alone, and the fused one equals simulate_fused on the raw road."""
    import tomllib

    from suspension.registry import make_inner
    from suspension.simulation.run import simulate_fused
    from suspension.studies.study import scenario_config
    from suspension.studies.sweep import build_controllers, chunk_task, run_chunk

    study = parse_study(tomllib.loads(MIXED))
    assert len({s["controller"] for s in study.scenarios}) > 1 and len({s["inner"] for s in study.scenarios}) > 1
    task = chunk_task(study, 0, build_controllers(study))
    batched = run_chunk(task)
    alone = run_chunk(study, 0, batched=False)
    assert {r["engine"] for r in batched} == {"kernels-fused", "kernels-stepped"}
    for b, a in zip(batched, alone, strict=True):
        if b["engine"] == "kernels-fused":
            assert b == a  # the same bits
        else:  # backstepping's numpy matmuls round by batch size (BLAS blocking): the last bits only
            assert b.keys() == a.keys() and b["status"] == a["status"] == "ok"
            for k, v in b.items():
                assert v == (pytest.approx(a[k], rel=1e-12, abs=0) if isinstance(v, float) else a[k]), k
    for row in batched:
        s = study.scenarios[row["scenario"]]
        if s["controller"] == "backstepping":
            continue
        cfg, road = scenario_config(s)
        one = simulate_fused(cfg.vehicle, road, task.controllers[s["controller"]], make_inner(s["inner"], cfg),
                             duration_s=0.4, record=False, metrics=True)["metrics"][0]
        assert row["status"] == "ok"
        assert row["rms_body_accel_FR"] == one["rms_body_accel_FR"]
        assert row["peak_deflection_FR"] == one["peak_deflection_FR"]


def test_swept_theta_does_not_split_the_batch(monkeypatch):
    """Five theta values (and five masses) in a chunk: one compiled call; the worker never parses."""
    import suspension.simulation.run as run
    import suspension.studies.sweep as sw

    study = parse_study({"study": {"duration_s": 0.2, "chunk_size": 5},
                         "parameters": {"controller": "lqr", "inner": "arc", "road.height_m": 0.05,
                                        "actuator.theta": [3.0e11, 3.3e11, 3.6e11, 3.9e11, 4.2e11],
                                        "vehicle.sprung_mass_kg": 1400.0}})
    task = sw.chunk_task(study, 0)
    calls = []
    real = run.simulate_fused

    def counting(*a, **kw):
        calls.append(len(a[0]))
        return real(*a, **kw)

    def no_parse(*a, **kw):
        raise AssertionError("a worker parsed the study")

    monkeypatch.setattr(run, "simulate_fused", counting)
    monkeypatch.setattr(sw, "parse_study", no_parse)
    rows = sw.run_chunk(task)
    assert calls == [5] and len({r["in.actuator.theta"] for r in rows}) == 5
    assert all(r["status"] == "ok" for r in rows)
    calls.clear()
    sw.run_chunk(sw.chunk_task(study, 0, task.controllers, batched=False))
    assert calls == [1] * 5  # the reference path: each scenario alone


def test_chunk_index_refused():
    from suspension.studies.sweep import chunk_task, run_chunk

    study = parse_study({"study": {"duration_s": 0.1}, "parameters": {"road.height_m": 0.02}})
    with pytest.raises(ParameterError, match=r"chunk k = 3: must be a whole number in 0\.\.0"):
        chunk_task(study, 3)
    with pytest.raises(ParameterError, match="the task is chunk 0"):
        run_chunk(chunk_task(study, 0), 1)


def test_results_csv_is_the_one_table_writer_and_reads_back(tmp_path, monkeypatch):
    """results.csv is what outputs.table_text makes of the rows, and Python's csv module reads every
    cell back: a status holding a comma and a quote stays one cell, a NaN or None is empty."""
    import csv
    import json
    import math

    import suspension.studies.sweep as sw
    from suspension.outputs import table_text

    real = sw.run_chunk
    awkward = 'diverged at t = 0.1 s: "odd", state'

    def odd(src, k):
        rows = real(src, k)
        rows[0].update(status=awkward, rms_body_accel_FR=math.nan)
        return rows

    monkeypatch.setattr(sw, "run_chunk", odd)
    study = load_study(_toml(tmp_path, TINY))
    out = tmp_path / "out"
    text = run_study(study, out, executor="serial", progress=False).read_text()
    rows = [r for p in sorted((out / "chunks").glob("chunk-*.json")) for r in json.loads(p.read_text())["rows"]]
    assert text == table_text(rows)
    read = list(csv.DictReader(text.splitlines()))
    assert len(read) == 4 and read[0]["status"] == read[2]["status"] == awkward and read[1]["status"] == "ok"
    assert read[0]["rms_body_accel_FR"] == "" and float(read[1]["rms_body_accel_FR"]) > 0
