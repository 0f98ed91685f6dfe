import json
import subprocess
import sys

import pytest

from suspension.cli import main


def run(*args):
    return subprocess.run([sys.executable, "-m", "suspension.cli", *args], capture_output=True, text=True)


def test_modes_json(capsys):
    assert main(["modes", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 7 and set(rows[0]) == {"frequency_hz", "damping_ratio"}
    assert rows[0]["frequency_hz"] == pytest.approx(1.055, abs=1e-3)


def test_simulate_writes_outputs(tmp_path):
    out = tmp_path / "run"
    assert main(["simulate", "--controller", "passive", "--road", "mild", "--duration", "1", "--out",
                 str(out)]) == 0
    assert {p.name for p in out.iterdir()} == {"timeseries.csv", "metrics.json", "panels.png"}
    m = json.loads((out / "metrics.json").read_text())
    assert m["metrics"]["bumpstop_contacts_total"] == 0
    assert (out / "panels.png").stat().st_size > 10000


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
    path = tmp_path_factory.getbasetemp() / "design-cache"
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
    assert {p.name for p in out.iterdir()} == {"tracking.csv", "tracking.json", "tracking.png"}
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
