import json
import subprocess
import sys

import pytest

from shared import design_cache_dir
from suspension.cli import main
from suspension.exceptions import ParameterError


def run(*args):
    return subprocess.run([sys.executable, "-m", "suspension.cli", *args], capture_output=True, text=True)


def test_modes_json(capsys):
    assert main(["modes", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 7 and set(rows[0]) == {"frequency_hz", "damping_ratio", "label", "share"}
    assert [r["label"] for r in rows[:3]] == ["heave", "pitch", "roll"]
    assert rows[0]["frequency_hz"] == pytest.approx(1.055, abs=1e-3)


def test_simulate_writes_outputs(tmp_path):
    import os
    import stat
    from importlib.metadata import version

    from suspension.model.params import Config
    from suspension.model.road import preset

    out = tmp_path / "run"
    argv = ["simulate", "--controller", "passive", "--road", "mild", "--duration", "1", "--out", str(out)]
    old = os.umask(0o027)  # not the usual 022: a mode that merely happens to be 0644 cannot pass
    try:
        assert main(argv) == 0
    finally:
        os.umask(old)
    assert {p.name: stat.S_IMODE(p.stat().st_mode) for p in out.iterdir() if p.name[0] != "."} == {
        "timeseries.csv": 0o640, "metrics.json": 0o640, "panels.png": 0o640}
    assert stat.S_IMODE(out.stat().st_mode) == 0o750
    m = json.loads((out / "metrics.json").read_text())
    assert m["metrics"]["bumpstop_contacts_total"] == 0
    assert (out / "panels.png").stat().st_size > 10000
    # provenance: how the result was made
    assert m["suspension_version"] == version("suspension") and m["argv"] == argv
    assert m["config"] == Config().to_dict() and m["road"] == preset("mild").describe()
    assert (m["controller"], m["inner"], m["design_sha256"]) == ("passive", "ideal", None)
    assert m["engine"] == "kernels-fused"  # the compiled core ran it, the (passive) law inside the loop
    assert (m["dt_s"], m["duration_s"]) == (1e-3, 1.0)


def test_version(capsys):
    from importlib.metadata import version

    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.strip() == f"suspension {version('suspension')}"


@pytest.mark.parametrize("setup,args,needle", [
    (None, ["--road", "mild", "--dt", "0"], "dt = 0.0: must be"),
    (None, ["--road", "mild", "--duration", "-1"], "duration = -1.0"),
    (None, ["--road", "iso8608:Q"], "road.road_class"),
    ("x_m,left_m,right_m\n0,0,0\n1,nan,0\n", ["--road", "{road}"], "finite"),
    ("x_m,left_m\n0,0\n", ["--road", "{road}"], "header"),
    ("[vehicle]\nsprung_mass_kg = -1\n", ["--road", "mild", "--config", "{cfg}"], "vehicle.sprung_mass_kg"),
    ("[vehicle]\nmass = 1\n", ["--road", "mild", "--config", "{cfg}"], "unknown key"),
    ("[vehicle]\nsprung_mass_kg = nan\n", ["--road", "mild", "--config", "{cfg}"], "finite"),
    ("[vehicle]\nsprung_mass_kg = 'heavy'\n", ["--road", "mild", "--config", "{cfg}"], "must be a number"),
])
def test_bad_input_one_line_exit2_no_files(tmp_path, setup, args, needle):
    road = tmp_path / "road.csv"
    cfg = tmp_path / "cfg.toml"
    if setup is not None:
        (road if "x_m" in setup else cfg).write_text(setup)
    out = tmp_path / "out"
    args = [a.format(road=road, cfg=cfg) for a in args]
    r = run("simulate", *args, "--out", str(out))
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("suspension: error:") and needle in lines[0], r.stderr
    assert "Traceback" not in r.stderr
    assert not out.exists()
    assert not any(p.name.startswith(".out.tmp") for p in tmp_path.iterdir())


@pytest.fixture
def cache_env(tmp_path_factory, monkeypatch):
    path = design_cache_dir(tmp_path_factory)
    monkeypatch.setenv("SUSPENSION_CACHE", str(path))
    return path


def test_simulate_hydraulic_columns(tmp_path, cache_env):
    out = tmp_path / "h"
    assert main(["simulate", "--controller", "backstepping", "--inner", "arc", "--road", "mild",
                 "--duration", "0.5", "--out", str(out)]) == 0
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    for c in ("FR", "FL", "RR", "RL"):
        for name in ("force_desired", "spool", "theta_hat"):
            assert f"{name}_{c}" in header


def test_inner_loop_tracking_cli(tmp_path, cache_env, capsys):
    out = tmp_path / "tr"
    assert main(["inner-loop", "tracking", "--controller", "backstepping", "--road", "mild", "--duration", "1",
                 "--out", str(out)]) == 0
    assert {p.name for p in out.iterdir() if p.name[0] != "."} == {"tracking.csv", "tracking.json", "tracking.png"}
    data = json.loads((out / "tracking.json").read_text())
    assert set(data["errors"]) == {"arc", "backstepping"}


@pytest.mark.parametrize("content,needle", [
    ("{}", "missing key 'states'"),
    ("[1, 2", "not valid JSON"),
])
def test_malformed_design_file(tmp_path, content, needle):
    d = tmp_path / "design.json"
    d.write_text(content)
    r = run("simulate", "--controller", "fuzzy-hinf", "--design", str(d), "--road", "mild", "--out",
            str(tmp_path / "o"))
    assert r.returncode == 2 and needle in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_unknown_preset_one_line():
    r = run("design", "--preset", "nonsense", "--out", "x.json")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "nonsense" in r.stderr


# ------------------------------------------------------------------ every command: bad input, before any work
STUDY_OK = '[study]\nduration_s = 0.2\n[parameters]\n"road.height_m" = 0.05\n'


@pytest.fixture
def no_work(monkeypatch):
    """Any solve or run before the input is checked fails the test: refusals come before work."""
    import suspension.analysis.innerloop
    import suspension.design.solve
    import suspension.paper.reproduce
    import suspension.simulation.engine
    import suspension.studies.sweep

    def work(*a, **k):
        raise AssertionError("work was done before the input was checked")

    for mod, name in ((suspension.design.solve, "synthesize"), (suspension.simulation.engine, "simulate"),
                      (suspension.analysis.innerloop, "tracking_study"),
                      (suspension.analysis.innerloop, "frequency_response"),
                      (suspension.paper.reproduce, "simulate"), (suspension.studies.sweep, "run_chunk")):
        monkeypatch.setattr(mod, name, work)


def _unwritable(tmp_path):
    import os

    if os.geteuid() == 0:  # chmod does not stop root; /proc refuses new entries even to root
        return "/proc/suspension-test/out"
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o500)
    return str(d / "out")


BAD = [
    (["simulate", "--road", "mild", "--dt", "0.005"], "--dt = 0.005: the ISO 2631-1"),
    (["simulate", "--road", "mild", "--out", ""], "--out = '': an empty path"),
    (["simulate", "--road", "mild", "--out", "{file}"], "exists and is not a folder"),
    (["simulate", "--road", "mild", "--out", "{file}/sub"], "is not a folder; the output cannot go under it"),
    (["simulate", "--road", "mild", "--out", "/dev/null/x"], "'/dev/null' is not a folder"),
    (["simulate", "--road", "mild", "--out", "{unwritable}"], "writ"),
    (["simulate", "--road", "mild", "--config", "{latin1}"], "not UTF-8 text"),
    (["simulate", "--road", "mild", "--config", "{shape}"], "[vehicle] must be a table"),
    (["modes", "--config", "{latin1}"], "not UTF-8 text"),
    (["design", "--out", "{tmp}"], "is a folder; give a file name"),
    (["design", "--out", "{file}/design.json"], "is not a folder"),
    (["design", "--out", ""], "an empty path"),
    (["design", "--out", "/dev/null/design.json"], "'/dev/null' is not a folder"),
    (["inner-loop", "tracking", "--theta-factor", "inf"], "--theta-factor = inf"),
    (["inner-loop", "tracking", "--duration", "nan"], "--duration = nan"),
    (["inner-loop", "tracking", "--out", "{file}"], "exists and is not a folder"),
    (["inner-loop", "frequency", "--masses", "abc"], "--masses = 'abc': must be comma-separated"),
    (["inner-loop", "frequency", "--masses", ""], "--masses = '': must be"),
    (["inner-loop", "frequency", "--masses", "1e400"], "--masses = '1e400': must be"),
    (["inner-loop", "frequency", "--masses", "1300,,1500"], "--masses = '1300,,1500'"),
    (["inner-loop", "frequency", "--masses", "-5"], "--masses = '-5'"),
    (["inner-loop", "frequency", "--out", "/dev/null/x"], "'/dev/null' is not a folder"),
    (["reproduce", "--out", "{file}"], "exists and is not a folder"),
    (["reproduce", "--out", "/dev/null/x"], "'/dev/null' is not a folder"),
    (["reproduce", "--config", "{latin1}"], "not UTF-8 text"),
    (["sweep", "{study_ok}", "--dask", "localhost:8786"], "--dask = 'localhost:8786'"),
    (["sweep", "{study_ok}", "--out", "{file}"], "exists and is not a folder"),
    (["sweep", "{study_ok}", "--workers", "0"], "--workers = 0"),
    (["sweep", "{study_dt}"], "study.dt_s = 0.005: the ISO 2631-1"),
    (["sweep", "{study_5}"], "study = 5: must be a table"),
    (["sweep", "{latin1}"], "study file"),
]


@pytest.mark.parametrize("args,needle", BAD, ids=[" ".join(a[:2]) + f" #{i}" for i, (a, _) in enumerate(BAD)])
def test_bad_input_every_command(tmp_path, capsys, no_work, args, needle):
    files = {"file": tmp_path / "file.txt", "latin1": tmp_path / "latin1.toml", "shape": tmp_path / "shape.toml",
             "study_ok": tmp_path / "ok.toml", "study_dt": tmp_path / "dt.toml", "study_5": tmp_path / "five.toml"}
    files["file"].write_text("x")
    files["latin1"].write_bytes(b'[vehicle]\n# d\xe9faut\n')
    files["shape"].write_text("vehicle = 5\n")
    files["study_ok"].write_text(STUDY_OK)
    files["study_dt"].write_text(STUDY_OK.replace("duration_s = 0.2", "dt_s = 0.005"))
    files["study_5"].write_text('study = 5\n[parameters]\n"road.height_m" = 0.05\n')
    fmt = {**{k: str(v) for k, v in files.items()}, "tmp": str(tmp_path), "unwritable": _unwritable(tmp_path)}
    argv = [a.format(**fmt) for a in args]
    if "--out" not in argv and args[0] != "modes":
        argv += ["--out", str(tmp_path / ("d.json" if args[0] == "design" else "out"))]
    before = sorted(p.name for p in tmp_path.iterdir())
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("suspension: error:") and needle in err[0], err
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written, nothing half-done


def test_design_checks_out_before_the_solve_and_writes_the_umask_mode(tmp_path, monkeypatch, capsys):
    import os
    import stat

    import suspension.design.solve as syn

    class Fake:
        gamma, status, solve_time_s, certified = 18.0, "optimal", 0.1, True
        certificate = {"checks": {"lmi": {"passed": True, "figure": -1.0}}, "failed": []}

        def to_json(self):
            return {"gamma": self.gamma}

    monkeypatch.setattr(syn, "synthesize", lambda vehicle, spec: Fake())
    old = os.umask(0o027)
    try:
        assert main(["design", "--no-cache", "--out", str(tmp_path / "sub" / "design.json")]) == 0
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "sub" / "design.json").stat().st_mode) == 0o640  # not mkstemp's 0600
    assert json.loads((tmp_path / "sub" / "design.json").read_text()) == {"gamma": 18.0}


def test_progress_to_a_log_is_whole_lines(monkeypatch):
    import io

    import suspension.cli as cli

    clock = [0.0]
    monkeypatch.setattr(cli.time, "perf_counter", lambda: clock[0])
    buf = io.StringIO()  # not a terminal, as a log file or a pipe
    monkeypatch.setattr(cli.sys, "stderr", buf)
    cb = cli._progress("simulate")
    for k in range(1, 301):  # 300 updates over 30 s
        clock[0] = 0.1 * k
        cb(k, 300)
    text = buf.getvalue()
    assert "\r" not in text
    lines = text.splitlines()
    assert len(lines) in range(1, 5) and lines[-1].startswith("simulate: 100%")  # whole lines, a few


def test_dask_without_scheduler_is_one_line(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(STUDY_OK)
    out = tmp_path / "out"
    # -q: no progress line, however slow the scenario check is under load
    r = run("sweep", str(p), "--out", str(out), "--dask", "tcp://127.0.0.1:1", "-q")
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        "suspension: error: --dask = 'tcp://127.0.0.1:1': cannot reach the Dask scheduler at tcp://127.0.0.1:1"), lines
    assert not out.exists()


@pytest.mark.parametrize("args,needle", [
    (["inner-loop", "frequency", "--theta-factor", "5"], "--theta-factor = 5.0: applies to the tracking analysis"),
    (["inner-loop", "frequency", "--road", "mild"], "--road = 'mild': applies to the tracking analysis"),
    (["inner-loop", "tracking", "--masses", "1300"], "--masses = '1300': applies to the frequency analysis"),
    (["inner-loop", "tracking", "--law", "arc"], "--law = 'arc': applies to the frequency analysis"),
    (["simulate", "--road", "mild", "--seed", "3"], "--seed = 3: applies to a random road"),
])
def test_an_option_that_does_not_apply_is_an_error(tmp_path, capsys, args, needle):
    out = tmp_path / "o"
    assert main([*args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err
    assert not out.exists()


def test_an_output_file_never_replaces_a_device_or_an_unrelated_file(tmp_path, capsys):
    import os

    from suspension.outputs import atomic_write_text

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)  # like /dev/null: not a regular file, a rename would replace it
    assert main(["design", "--out", str(fifo)]) == 2
    assert "not a regular file" in capsys.readouterr().err and fifo.is_fifo()
    with pytest.raises(ParameterError, match="not a regular file"):
        atomic_write_text(fifo, "x")
    assert fifo.is_fifo()
    other = tmp_path / "notes.json"
    other.write_text('{"mine": 1}')
    assert main(["design", "--out", str(other)]) == 2
    assert "is not a suspension-design file" in capsys.readouterr().err
    assert other.read_text() == '{"mine": 1}'
