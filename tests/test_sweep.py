"""Studies: expansion and refusals, executors giving one table, resume, a worker dying."""

import subprocess
import sys

import pytest

from suspension.params import ParameterError
from suspension.study import load_study, parse_study
from suspension.sweep import KILL_ENV, run_study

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
    monkeypatch.setenv("SUSPENSION_CACHE", str(tmp_path_factory.getbasetemp() / "design-cache"))


@pytest.fixture
def study(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(STUDY)
    return load_study(p)


def test_grid_and_montecarlo_expansion():
    import tomllib

    s = parse_study(tomllib.loads(STUDY))
    assert len(s.scenarios) == 6 and s.n_chunks == 3 and set(s.swept) == {"controller", "road.height_m"}
    mc = {"study": {"kind": "montecarlo", "samples": 50, "seed": 3},
          "parameters": {"vehicle.sprung_mass_kg": {"uniform": [1200, 1500]}, "road.height_m": 0.05,
                         "controller": ["passive", "lqr"]}}
    a, b = parse_study(mc), parse_study(mc)
    assert a.scenarios == b.scenarios and len(a.scenarios) == 50  # seeded: reproducible
    masses = [x["vehicle.sprung_mass_kg"] for x in a.scenarios]
    assert 1200 <= min(masses) and max(masses) <= 1500 and len(set(masses)) == 50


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
    from suspension.controllers import make_controller, make_inner
    from suspension.engine import simulate
    from suspension.fastpath import simulate_fast
    from suspension.study import scenario_config, split_config
    from suspension.sweep import run_chunk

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
