"""``suspension compare`` and :mod:`suspension.studies.compare`: each row is the run ``simulate`` makes
(checked against separate runs, in the library and through the CLI), the PSD is Welch's (checked on a
known sine and against scipy on a separately recorded run), bad inputs are refused before any work,
and every controller has its one colour in the figures."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from shared import design_cache_dir
from suspension.cli import main
from suspension.model.params import Config
from suspension.model.road import parse_road, preset
from suspension.registry import CONTROLLERS, make_controller, make_inner
from suspension.simulation.engine import simulate
from suspension.simulation.metrics import metrics
from suspension.studies.compare import body_accel_psd, compare, metric_unit, parse_controllers, wk_gain


def _csv_rows(path):
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.reader(fh))


def _cell(text):
    value = float(text)
    return int(value) if value.is_integer() and "." not in text and "e" not in text else value


# ------------------------------------------------------------------------------------ rows = separate runs
@pytest.mark.parametrize("inner", ["ideal", "arc"])
def test_rows_equal_separate_simulate_runs(inner):
    cfg = Config()
    road = preset("mild")
    names = ["passive", "lqr", "backstepping"]  # fused (PDC form) and stepped (a Python law) engines
    cmp = compare(cfg, names, road, inner, duration_s=0.6)
    assert [r["controller"] for r in cmp.table] == names
    for row in cmp.table:
        alone = simulate(cfg.vehicle, road, make_controller(row["controller"], cfg), make_inner(inner, cfg),
                         duration_s=0.6, labels=[row["controller"]])
        expected = metrics(alone)
        assert list(row) == ["controller", *expected]  # metrics.json's names, in its order
        assert {k: v for k, v in row.items() if k != "controller"} == expected  # exact, not approx
    # the controllers differ: the rows are not one run copied
    assert len({r["rms_body_accel_FR"] for r in cmp.table}) == 3


def test_cli_rows_equal_simulate_metrics_json(tmp_path, capsys):
    sim = tmp_path / "sim"
    out = tmp_path / "cmp"
    common = ["--road", "bump:height_m=0.04,length_m=3", "--inner", "arc", "--duration", "0.5"]
    assert main(["simulate", "--controller", "lqr", *common, "--out", str(sim)]) == 0
    argv = ["compare", "--controllers", "passive,lqr", *common, "--out", str(out)]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "wrote" in printed and "lqr: RMS FR body accel" in printed
    assert {p.name for p in out.iterdir() if p.name[0] != "."} == {"metrics.csv", "metrics.md", "panels.png",
                                                                   "compare.json"}
    m = json.loads((sim / "metrics.json").read_text())["metrics"]
    rows = _csv_rows(out / "metrics.csv")
    assert rows[0] == ["controller", *m]  # the controller column first, then metrics.json's names
    assert [r[0] for r in rows[1:]] == ["passive", "lqr"]
    lqr = dict(zip(rows[0][1:], map(_cell, rows[2][1:]), strict=True))
    assert lqr == m  # every digit: both files write floats as repr
    # metrics.md: one row per metric with its unit, one column per controller
    md = (out / "metrics.md").read_text().splitlines()
    assert md[2] == "| metric | unit | passive | lqr |"
    i = rows[0].index("rms_deflection_FR")
    assert f"| rms_deflection_FR | m | {float(rows[1][i]):.4g} | {float(rows[2][i]):.4g} |" in md
    assert len(md) == 4 + len(m)  # heading, blank, header, rule, one line per metric
    # provenance
    data = json.loads((out / "compare.json").read_text())
    assert data["argv"] == argv and data["controllers"] == ["passive", "lqr"] and data["inner"] == "arc"
    assert data["road"] == parse_road("bump:height_m=0.04,length_m=3").describe()
    assert data["config"] == Config().to_dict() and (data["dt_s"], data["duration_s"]) == (1e-3, 0.5)
    assert data["metrics"]["lqr"] == m and "psd" not in data


def test_metric_units_follow_the_names():
    units = {"body_accel": "m/s²", "deflection": "m", "force": "N"}
    assert metric_unit("peak_force_RL", units) == "N"
    assert metric_unit("rms_body_accel_FR", units) == "m/s^2"  # the one table's unit (simulation.names)
    assert metric_unit("peak_valve_current_RL", {"valve_current": "A"}) == "A"  # a signal of your own inner loop
    assert metric_unit("peak_deflection_ratio_FR", units) == "-"  # not the deflection's m
    assert metric_unit("actuator_energy_j_total", units) == "J"
    assert metric_unit("wk_rms_heave_accel", units) == "m/s^2"
    assert metric_unit("no_such_metric", units) == ""


# ------------------------------------------------------------------------------------ the PSD
def test_psd_of_a_known_sine_and_white_noise():
    dt = 1e-3
    t = np.arange(0.0, 16.0, dt)
    amp, f0 = 1.5, 2.0
    f, p = body_accel_psd(amp * np.sin(2 * np.pi * f0 * t) + 0.3, dt)  # the mean is removed
    df = f[1] - f[0]
    assert df == pytest.approx(1.0 / 4.0)  # 4 s segments
    assert f[np.argmax(p)] == pytest.approx(f0)
    assert np.sum(p) * df == pytest.approx(amp ** 2 / 2, rel=1e-3)  # Parseval: the sine's variance
    band = np.abs(f - f0) <= 2 * df
    assert np.sum(p[band]) / np.sum(p) > 0.999  # all of it at f0
    # white noise of variance s^2 has the flat one-sided density 2 s^2 dt
    noise = np.random.default_rng(7).normal(0.0, 0.4, 200_000)
    f, p = body_accel_psd(noise, dt)
    assert np.median(p[1:-1]) == pytest.approx(2 * 0.4 ** 2 * dt, rel=0.05)


def test_psd_refuses_a_diverged_record():
    from suspension.exceptions import ParameterError

    with pytest.raises(ParameterError, match="not a finite number"):
        body_accel_psd(np.array([0.0, 1.0, np.nan] * 10), 1e-3)


def test_wk_gain_matches_iso_2631_table():
    # ISO 2631-1 (1997) Table 3, Wk at the one-third-octave frequencies 0.5, 2.5, 10, 16 Hz
    assert wk_gain(np.array([0.5, 2.5, 10.0, 16.0])) == pytest.approx([0.418, 0.631, 0.988, 0.768], rel=0.02)


def test_random_road_writes_psd_equal_to_welch_of_a_separate_run(tmp_path):
    from scipy import signal as sps

    common = ["--road", "iso8608:D", "--seed", "2", "--duration", "2.5"]
    assert main(["simulate", "--controller", "passive", *common, "--out", str(tmp_path / "sim")]) == 0
    out = tmp_path / "cmp"
    assert main(["compare", "--controllers", "lqr,passive", *common, "--out", str(out)]) == 0
    assert {"psd.png", "psd.csv"} <= {p.name for p in out.iterdir()}
    assert (out / "psd.png").stat().st_size > 10000
    ts = _csv_rows(tmp_path / "sim" / "timeseries.csv")
    col = ts[0].index("body_accel_FR")
    accel = np.array([float(r[col]) for r in ts[1:]])
    f, p = sps.welch(accel, fs=1000.0, window="hann", nperseg=accel.size, noverlap=accel.size // 2)
    rows = _csv_rows(out / "psd.csv")
    assert rows[0] == ["frequency_hz", "psd_body_accel_FR_lqr", "psd_body_accel_FR_passive"]
    got = np.array([[float(x) for x in r] for r in rows[1:]])
    np.testing.assert_allclose(got[:, 0], f, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got[:, 2], p, rtol=1e-9, atol=0)
    assert not np.allclose(got[:, 1], got[:, 2])  # lqr is not passive
    data = json.loads((out / "compare.json").read_text())
    assert data["psd"]["signal"] == "body_accel_FR"


def test_a_bump_writes_no_psd(tmp_path):
    cmp = compare(Config(), ["passive"], preset("mild"), duration_s=0.3)
    assert cmp.psd is None
    from suspension.studies.compare import write_comparison

    written = write_comparison(cmp, tmp_path / "o")
    assert "psd.png" not in written and not (tmp_path / "o" / "psd.png").exists()


# ------------------------------------------------------------------------------------ bad input
@pytest.fixture
def no_work(monkeypatch):
    """A run, a design solve or a design read before the input is checked fails the test."""
    import suspension.design.solve
    import suspension.registry
    import suspension.simulation.engine
    import suspension.studies.compare

    def work(*a, **k):
        raise AssertionError("work was done before the input was checked")

    for mod, name in ((suspension.design.solve, "synthesize"), (suspension.simulation.engine, "simulate"),
                      (suspension.studies.compare, "simulate"), (suspension.registry, "design_for")):
        monkeypatch.setattr(mod, name, work)


@pytest.mark.parametrize("args,needle", [
    (["--controllers", "passive,skyhook"], "--controllers = 'passive,skyhook': unknown controller 'skyhook';"
                                           " allowed: passive, fuzzy-hinf, hinf, lqr, backstepping"),
    (["--controllers", "lqr,passive,lqr"], "--controllers = 'lqr,passive,lqr': lqr is given twice"),
    (["--controllers", ""], "--controllers = '': names no controller"),
    (["--controllers", " , "], "names no controller"),
    (["--controllers", "passive,,lqr"], "has an empty item"),
    (["--controllers", "passive", "--road", "iso8608:Q"], "road.road_class"),
    (["--controllers", "passive", "--road", "bump:height=1"], "unknown key 'height'"),
    (["--controllers", "passive", "--road", "mild", "--seed", "3"], "--seed = 3: applies to a random road"),
    (["--controllers", "passive,lqr", "--preset", "physical"], "--preset = 'physical': --controllers passive,lqr"
                                                                 " take no LMI design"),
    (["--controllers", "passive", "--design", "d.json"], "--design = 'd.json'"),
    (["--controllers", "passive", "--dt", "0.01"], "--dt = 0.01: the ISO 2631-1"),
    (["--controllers", "passive", "--duration", "-1"], "duration = -1.0"),
    (["--controllers", "passive", "--out", "/dev/null/x"], "'/dev/null' is not a folder"),
    (["--controllers", "passive", "--out", "file.txt"], "exists and is not a folder"),
    (["--controllers", "passive", "--config", "latin1.toml"], "not UTF-8 text"),
    (["--controllers", "passive", "--config", "bad.toml"], "vehicle.sprung_mass_kg"),
    (["--controllers", "fuzzy-hinf,passive", "--config", "stiff.toml"], "stability limit for the wheel-hop mode"),
    (["--controllers", "passive", "--road", "bump:height_m=0.05,length_m=0.02"], "length_m"),
])
def test_bad_input_one_line_exit2_nothing_written(tmp_path, capsys, no_work, monkeypatch, args, needle):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "file.txt").write_text("x")
    (tmp_path / "latin1.toml").write_bytes(b"[vehicle]\n# d\xe9faut\n")
    (tmp_path / "bad.toml").write_text("[vehicle]\nsprung_mass_kg = -1\n")
    (tmp_path / "stiff.toml").write_text("[research]\nallow_implausible = true\n"  # a 1.9 GN/m tyre: research
                                         "[vehicle]\ntyre_front_npm = 1.9e9\ntyre_rear_npm = 1.9e9\n")
    before = sorted(tmp_path.iterdir())
    given = dict(zip(args[::2], args[1::2], strict=True))
    options = {"--road": "mild", "--out": "out", **given}
    assert main(["compare", *[x for kv in options.items() for x in kv]]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("suspension: error: ") and needle in err[0], err
    assert sorted(tmp_path.iterdir()) == before  # no output folder, no temporary one


def test_bad_input_in_a_subprocess_has_no_traceback(tmp_path):
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "suspension.cli", "compare", "--controllers", "passive,passive",
                        "--road", "mild", "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert "passive is given twice" in r.stderr and not (tmp_path / "o").exists()


def test_parse_controllers_accepts_every_registry_name_once():
    assert parse_controllers(",".join(CONTROLLERS)) == CONTROLLERS
    assert parse_controllers(list(CONTROLLERS[:2])) == CONTROLLERS[:2]


class _NaNAfter:
    """A broken controller: NaN from ``t0`` on."""

    name = "broken"

    def __init__(self, t0):
        self.t0 = t0

    def __call__(self, obs, car):
        return np.full((obs.x.shape[0], 4), np.nan if obs.t >= self.t0 else 0.0)


def test_a_diverged_controller_is_an_error_not_a_row():
    from suspension.exceptions import DivergedError

    with pytest.raises(DivergedError, match=r"scenario 0 \(broken\) diverged at t = 0.101 s"):
        compare(Config(), {"passive": make_controller("passive", Config()), "broken": _NaNAfter(0.1)},
                preset("mild"), "ideal", duration_s=0.3)


def test_cli_of_a_diverging_controller_exits_1_and_writes_nothing(tmp_path, monkeypatch, capsys):
    import suspension.registry as cmp_module  # where every command's controllers are made

    real = cmp_module.make_controller
    monkeypatch.setattr(cmp_module, "make_controller",
                        lambda name, cfg, design=None: _NaNAfter(0.1) if name == "lqr" else real(name, cfg, design))
    out = tmp_path / "out"
    rc = main(["compare", "--controllers", "passive,lqr", "--road", "mild", "--duration", "0.3", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and not out.exists() and list(tmp_path.iterdir()) == []
    assert err[-1] == "suspension: error: scenario 0 (lqr) diverged at t = 0.101 s: controller 'broken'" \
        " (_NaNAfter) returned a force that is not finite (nan N at FR)"


# ------------------------------------------------------------------------------------ colours
def _has_colour(png, hex_colour, tol=2.0 / 255):
    import matplotlib.image as mpimg

    rgb = mpimg.imread(png)[..., :3]
    want = np.array([int(hex_colour[i:i + 2], 16) / 255 for i in (1, 3, 5)])
    return bool(np.any(np.all(np.abs(rgb - want) <= tol, axis=-1)))


def test_every_controller_has_its_own_colour():
    from suspension.analysis.plots import CONTROLLER_COLOURS, colour_of
    from suspension.exceptions import ParameterError

    assert set(CONTROLLER_COLOURS) == set(CONTROLLERS)
    assert len({colour_of(n) for n in CONTROLLERS}) == len(CONTROLLERS)
    # a label of the user's own has a colour too (issue 20.12), never a built-in one's
    assert colour_of("skyhook") not in CONTROLLER_COLOURS.values() and colour_of("skyhook") == colour_of("skyhook")
    with pytest.raises(ParameterError, match="has no colour"):
        colour_of("")


def test_figures_draw_each_controller_in_its_colour(tmp_path):
    from suspension.analysis.plots import colour_of, plot_forces, plot_panels

    cmp = compare(Config(), ["passive", "backstepping"], preset("mild"), duration_s=0.5)
    plot_panels(cmp.runs, tmp_path / "p.png")
    # matplotlib's own cycle would draw them blue and orange; lqr's blue is absent here
    assert _has_colour(tmp_path / "p.png", colour_of("passive"))
    assert _has_colour(tmp_path / "p.png", colour_of("backstepping"))
    assert not _has_colour(tmp_path / "p.png", colour_of("lqr"))
    assert not _has_colour(tmp_path / "p.png", "#ff7f0e")
    # the reproduction's labels are systems, not names: it passes its colours
    from suspension.paper.reproduce import SYSTEM_CONTROLLERS

    colours = {s: colour_of(c) for s, c in SYSTEM_CONTROLLERS.items()}
    runs = {"T-S fuzzy H∞": cmp.runs["backstepping"]}
    plot_forces({"mild": runs}, tmp_path / "f.png", colours=colours)
    assert _has_colour(tmp_path / "f.png", colour_of("fuzzy-hinf"))
    assert not _has_colour(tmp_path / "f.png", colour_of("lqr"))


@pytest.mark.slow
def test_design_controllers_get_their_design_as_simulate_does(tmp_path, tmp_path_factory):
    """The cached paper design, and a design file given to the controller of its rule count (~30 s once)."""
    from suspension.design import DesignCache, save_design
    from suspension.exceptions import ParameterError
    from suspension.registry import design_for

    cache = DesignCache(design_cache_dir(tmp_path_factory))
    cfg = Config()
    design = design_for("fuzzy-hinf", cfg, cache=cache)
    ctrl = make_controller("fuzzy-hinf", cfg, design=design)
    alone = metrics(simulate(cfg.vehicle, preset("mild"), ctrl, make_inner("arc", cfg), duration_s=0.5,
                             labels=["fuzzy-hinf"]))
    cmp = compare(cfg, ["fuzzy-hinf", "passive"], preset("mild"), "arc", duration_s=0.5, cache=cache)
    assert {k: v for k, v in cmp.table[0].items() if k != "controller"} == alone
    assert math.isfinite(alone["rms_body_accel_FR"])
    path = tmp_path / "design.json"
    save_design(design, path)
    from_file = compare(cfg, ["passive", "fuzzy-hinf"], preset("mild"), "arc", duration_s=0.5, design_path=path)
    assert {k: v for k, v in from_file.table[1].items() if k != "controller"} == alone
    assert from_file.controller_objects["fuzzy-hinf"].design_sha256 is not None
    with pytest.raises(ParameterError, match=r"holds a 16-rule design \(a design for fuzzy-hinf\), and"
                                             r" controllers does not list fuzzy-hinf; controllers lists hinf"):
        compare(cfg, ["hinf", "passive"], preset("mild"), design_path=path, cache=cache)
    with pytest.raises(ParameterError, match="a design file carries its own preset"):
        compare(cfg, ["fuzzy-hinf"], preset("mild"), design_path=path, preset="paper")
