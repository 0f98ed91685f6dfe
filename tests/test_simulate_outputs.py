"""``simulate``'s output options: --format csv|npz|parquet read back by independent readers, --decimate,
--json, --quiet (every command), --animate; refusals before any work."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from suspension.cli import main
from suspension.model.params import CORNERS, Config
from suspension.model.road import parse_road
from suspension.registry import make_controller, make_inner
from suspension.simulation.engine import simulate

DURATION = 0.5
ARGV = ["simulate", "--controller", "passive", "--road", "mild", "--duration", str(DURATION)]


@pytest.fixture(scope="module")
def reference():
    """The same run made through the library, separately from the CLI."""
    cfg = Config()
    road = parse_road("mild", duration_s=DURATION)
    return simulate(cfg.vehicle, road, make_controller("passive", cfg), make_inner("ideal", cfg),
                    duration_s=DURATION, dt_s=1e-3, labels=["passive"])


def _expected_columns(res, step):
    """name -> (values every ``step``-th sample, unit), built here from the signals, not by Results.columns."""
    cols = {"time_s": (res.time_s[::step], "s")}
    for name, v in res.signals.items():
        if v.ndim == 3:
            for c, corner in enumerate(CORNERS):
                cols[f"{name}_{corner}"] = (v[::step, 0, c], res.units[name])
        else:
            cols[name] = (v[::step, 0], res.units[name])
    return cols


@pytest.mark.parametrize("fmt,step", [("csv", 1), ("csv", 7), ("npz", 7), ("parquet", 7)])
def test_each_format_reads_back_with_an_independent_reader(tmp_path, capsys, reference, fmt, step):
    out = tmp_path / "run"
    assert main([*ARGV, "--format", fmt, "--decimate", str(step), "--out", str(out)]) == 0
    assert {p.name for p in out.iterdir() if p.name[0] != "."} == {f"timeseries.{fmt}", "metrics.json", "panels.png"}
    meta = json.loads((out / "metrics.json").read_text())
    want = _expected_columns(reference, step)
    assert meta["timeseries"] == {"file": f"timeseries.{fmt}", "format": fmt, "decimate": step,
                                  "sample_interval_s": 1e-3 * step,
                                  "units": {k: u for k, (_, u) in want.items()}}  # a CSV's units are here
    n = len(reference.time_s[::step])
    assert n == -(-len(reference.time_s) // step)
    path = out / f"timeseries.{fmt}"
    if fmt == "csv":
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
        header, body = rows[0], np.array(rows[1:], dtype=float)
        assert header == list(want) and body.shape == (n, len(want))
        for k, name in enumerate(header):
            np.testing.assert_array_equal(body[:, k], want[name][0])  # exact: shortest round-trip text
    elif fmt == "npz":
        with np.load(path, allow_pickle=False) as z:
            header = json.loads(str(z["__header__"]))
            np.testing.assert_array_equal(z["time_s"], reference.time_s[::step])
            assert {k[4:] for k in z.files if k.startswith("sig_")} == set(reference.signals)
            for name, v in reference.signals.items():
                np.testing.assert_array_equal(z[f"sig_{name}"], v[::step])
        assert header["units"] == reference.units and header["labels"] == ["passive"]
        assert header["provenance"]["timeseries"]["decimate"] == step
        assert header["provenance"]["argv"] == meta["argv"]
    else:
        import pyarrow.parquet as pq

        table = pq.read_table(path)
        assert table.column_names == list(want) and table.num_rows == n
        for name, (values, unit) in want.items():
            np.testing.assert_array_equal(table.column(name).to_numpy(), values)
            assert table.schema.field(name).metadata[b"unit"].decode() == unit
        prov = json.loads(table.schema.metadata[b"suspension_provenance"])
        assert prov["timeseries"]["format"] == "parquet" and prov["config"] == Config().to_dict()


def test_metrics_use_every_sample_whatever_the_decimation(tmp_path, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    assert main([*ARGV, "--out", str(a)]) == 0
    assert main([*ARGV, "--decimate", "50", "--out", str(b)]) == 0
    ma, mb = (json.loads((p / "metrics.json").read_text())["metrics"] for p in (a, b))
    assert ma == mb


def test_json_prints_metrics_json_and_nothing_else_on_stdout(tmp_path, capsys):
    out = tmp_path / "run"
    assert main([*ARGV, "--json", "--out", str(out)]) == 0
    cap = capsys.readouterr()
    assert json.loads(cap.out) == json.loads((out / "metrics.json").read_text())
    assert "wrote" in cap.err and "peak deflection" in cap.err  # the info lines moved to stderr


@pytest.mark.parametrize("where", ["after", "before"])
def test_quiet_says_nothing_but_writes_the_same(tmp_path, capsys, where):
    out = tmp_path / "run"
    argv = [*ARGV, "--out", str(out)]
    argv = [*argv, "--quiet"] if where == "after" else ["--quiet", *argv]
    assert main(argv) == 0
    cap = capsys.readouterr()
    assert (cap.out, cap.err) == ("", "")
    assert {p.name for p in out.iterdir() if p.name[0] != "."} == {"timeseries.csv", "metrics.json", "panels.png"}
    assert main([*ARGV, "--quiet", "--json", "--out", str(tmp_path / "j")]) == 0  # asked for: still printed
    cap = capsys.readouterr()
    assert json.loads(cap.out)["metrics"] and cap.err == ""


def test_quiet_still_reports_errors(tmp_path, capsys):
    assert main([*ARGV, "--quiet", "--dt", "0", "--out", str(tmp_path / "o")]) == 2
    cap = capsys.readouterr()
    assert cap.out == "" and cap.err.startswith("suspension: error: --dt = 0.0") and len(cap.err.splitlines()) == 1


def test_quiet_on_design(tmp_path, monkeypatch, capsys):
    import suspension.design.solve as syn

    class Fake:
        gamma, status, solve_time_s, certified = 18.0, "optimal", 0.1, True
        certificate = {"checks": {"lmi": {"passed": True, "figure": -1.0}}, "failed": []}

        def to_json(self):
            return {"gamma": self.gamma}

    monkeypatch.setattr(syn, "synthesize", lambda vehicle, spec: Fake())
    assert main(["design", "--no-cache", "--out", str(tmp_path / "d.json")]) == 0
    cap = capsys.readouterr()
    assert "gamma^2" in cap.out and "solving" in cap.err
    assert main(["design", "--no-cache", "--quiet", "--out", str(tmp_path / "d2.json")]) == 0
    cap = capsys.readouterr()
    assert (cap.out, cap.err) == ("", "")
    Fake.certified = False
    Fake.certificate = {"checks": {"lmi": {"passed": False, "figure": 1.0}}, "failed": ["lmi"]}
    assert main(["design", "--no-cache", "--quiet", "--out", str(tmp_path / "d3.json")]) == 1
    cap = capsys.readouterr()  # why the exit code is 1 is still said
    assert cap.out == "" and "NOT certified" in cap.err


def test_animate_writes_a_gif_with_one_frame_per_25th_second(tmp_path, capsys):
    from PIL import Image

    out = tmp_path / "run"
    assert main([*ARGV[:-1], "0.4", "--animate", "--out", str(out)]) == 0
    assert "animation.gif" in capsys.readouterr().out
    with Image.open(out / "animation.gif") as im:
        assert im.n_frames == 11 and im.info["duration"] == 40  # t = 0, 0.04, ..., 0.4 s at 25 fps


@pytest.mark.parametrize("args,needle", [
    (["--decimate", "0"], "--decimate = 0: must be >= 1"),
    (["--decimate", "-3"], "--decimate = -3: must be >= 1"),
    (["--decimate", "2.5"], "--decimate: '2.5': must be a whole number"),
    (["--format", "xlsx"], "--format: invalid choice: 'xlsx'"),
    (["--animate", "avi"], "--animate: invalid choice: 'avi'"),
    (["--animate-exaggeration", "3"], "--animate-exaggeration = 3.0: applies with --animate only"),
    (["--animate", "--animate-exaggeration", "0"], "--animate-exaggeration = 0.0: must be > 0"),
    (["--animate", "--animate-exaggeration", "nan"], "--animate-exaggeration = nan"),
])
def test_bad_output_options_are_refused_before_any_work(tmp_path, capsys, monkeypatch, args, needle):
    import suspension.simulation.engine as engine

    monkeypatch.setattr(engine, "simulate", lambda *a, **k: pytest.fail("ran before the options were checked"))
    out = tmp_path / "o"
    try:
        code = main([*ARGV, *args, "--out", str(out)])
    except SystemExit as exc:  # argparse's own refusals (a type or a choice)
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("suspension: error:") and needle in err[0], err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_missing_writers_are_named_with_what_to_install(tmp_path, capsys, monkeypatch):
    import importlib.util
    import shutil

    import suspension.simulation.engine as engine

    monkeypatch.setattr(engine, "simulate", lambda *a, **k: pytest.fail("ran before the options were checked"))
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "pyarrow" else real(name, *a))
    assert main([*ARGV, "--format", "parquet", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--format = 'parquet' needs pyarrow" in err[0] and "pip install pyarrow" in err[0]
    monkeypatch.setattr(shutil, "which", lambda name: None)
    assert main([*ARGV, "--animate", "mp4", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--animate = 'mp4' needs the ffmpeg program" in err[0]
    assert list(tmp_path.iterdir()) == []
