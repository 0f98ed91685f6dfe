import dataclasses
import hashlib
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import signal as sps

from suspension.cli import main
from suspension.exceptions import ParameterError
from suspension.model import road as road_module
from suspension.model.road import (
    ISO_CLASSES,
    ISO_MARGIN_M,
    BumpRoad,
    ISO8608Road,
    ProfileRoad,
    Road,
    SineRoad,
    StepRoad,
    parse_road,
    preset,
)
from suspension.studies.study import make_road


def test_bump_shape_and_rear_delay():
    r = BumpRoad(0.1, length_m=4.0, speed_mps=8.0, start_m=2.0)
    wb = 2.6
    t = np.linspace(0, 2, 2001)
    d, v = r.corner_inputs(t, wb)
    assert d[:, 0].max() == pytest.approx(0.1, abs=1e-6)
    # rear follows front by wheelbase / speed
    lag = wb / 8.0
    i = np.argmax(d[:, 0])
    j = np.argmax(d[:, 2])
    assert t[j] - t[i] == pytest.approx(lag, abs=1e-3)
    # velocity is the time derivative of displacement
    np.testing.assert_allclose(np.gradient(d[:, 0], t), v[:, 0], atol=2e-3)


def test_sides():
    d, _ = BumpRoad(0.05, side="left").corner_inputs(np.array([0.35]), 2.6)
    assert d[0, 1] > 0 and d[0, 0] == 0 and d[0, 3] == 0


def test_presets():
    assert preset("mild").height_m == 0.03 and preset("malevolent").height_m == 0.12
    with pytest.raises(ParameterError, match="unknown preset"):
        preset("bumpy")


def test_iso8608_seeded_and_roughness():
    a = ISO8608Road("C", seed=3, length_m=2000)
    b = ISO8608Road("C", seed=3, length_m=2000)
    c = ISO8608Road("C", seed=4, length_m=2000)
    x = np.linspace(0, 1900, 50001)
    assert np.array_equal(a.profile(x)[0], b.profile(x)[0])
    assert not np.array_equal(a.profile(x)[0], c.profile(x)[0])
    # Displacement variance = integral of the PSD between n_min and n_max (Parseval)
    n = np.linspace(0.011, 10, 200001)
    var = np.trapezoid(ISO_CLASSES["C"] * (n / 0.1) ** -2, n)
    left, right = a.profile(x)
    assert np.var(left) == pytest.approx(var, rel=0.25)
    assert abs(np.corrcoef(left, right)[0, 1]) < 0.2  # independent tracks


def test_csv_profile(tmp_path):
    p = tmp_path / "r.csv"
    p.write_text("x_m,left_m,right_m\n0,0,0\n1,0.1,0\n2,0.1,0.05\n")
    r = ProfileRoad.from_csv(p, speed_mps=1.0)
    left, right = r.profile(np.array([-5.0, 0.5, 10.0]))
    np.testing.assert_allclose(left, [0, 0.05, 0.1])
    np.testing.assert_allclose(right, [0, 0, 0.05])
    sl, _ = r.slope(np.array([0.5, 1.5, 5]))
    np.testing.assert_allclose(sl, [0.1, 0, 0])


@pytest.mark.parametrize("text,needle", [
    ("x,left,right\n0,0,0\n", "header"),
    ("x_m,left_m,right_m\n0,0,0\n1,nan,0\n", "finite"),
    ("x_m,left_m,right_m\n0,0,0\n1,abc,0\n", "must be a number"),
    ("x_m,left_m,right_m\n0,0,0\n0,0,0\n", "increase strictly"),
    ("x_m,left_m,right_m\n0,0,0\n1,0\n", "needs 3"),
])
def test_csv_refusals(tmp_path, text, needle):
    p = tmp_path / "r.csv"
    p.write_text(text)
    with pytest.raises(ParameterError, match=needle):
        ProfileRoad.from_csv(p)


def test_step_and_parse():
    r = parse_road("step:height_m=-0.05,length_m=0.5,ramp_m=0.1", speed_mps=5.0)
    assert isinstance(r, StepRoad) and r.speed_mps == 5.0
    left, _ = r.profile(np.array([0.0, 1.2, 2.0]))
    np.testing.assert_allclose(left, [0, -0.05, 0])
    assert isinstance(parse_road("iso8608:B", seed=2), ISO8608Road)
    with pytest.raises(ParameterError, match="road_class"):
        parse_road("iso8608:Z")
    with pytest.raises(ParameterError, match="not a preset"):
        parse_road("nothing")
    with pytest.raises(ParameterError, match="length_m"):
        BumpRoad(0.1, length_m=0)


# --- issue 9: describe() is plain JSON for every road kind ----------------------------------------

def _every_kind(tmp_path):
    csv_path = tmp_path / "road.csv"
    csv_path.write_text("x_m,left_m,right_m\n-3,0,0\n0,0,0\n40,0.02,-0.01\n")
    return csv_path, [preset("mild"), BumpRoad(0.05, side="left"), SineRoad(0.01, wavelength_m=8.0),
                      StepRoad(-0.05, length_m=0.5), ISO8608Road("D", seed=4), ISO8608Road("B", length_m=300.0),
                      ProfileRoad(np.array([0.0, 1.0, 2.0]), np.zeros(3), np.ones(3) * 0.01),
                      ProfileRoad.from_csv(csv_path, speed_mps=12.0)]


def test_describe_of_every_kind_is_plain_json(tmp_path):
    csv_path, roads = _every_kind(tmp_path)
    kinds = {c for c in vars(road_module).values()
             if isinstance(c, type) and issubclass(c, Road) and c is not Road}
    assert kinds <= {type(r) for r in roads}  # a new road kind must be added here
    for r in roads:
        d = r.describe()
        assert json.loads(json.dumps(d, allow_nan=False)) == d, type(r).__name__
        assert d["kind"] == type(r).__name__ and d["speed_mps"] == r.speed_mps
    iso = roads[4].describe()
    assert (iso["road_class"], iso["seed"], iso["length_m"], iso["dx_m"], iso["n_min"], iso["n_max"],
            iso["ramp_m"]) == ("D", 4, None, 0.02, 0.011, 10.0, 20.0)
    assert iso["gd_n0_m3"] == pytest.approx(1024e-6)
    assert roads[5].describe()["length_m"] == 300.0
    csv_d = roads[-1].describe()
    assert csv_d == {"kind": "ProfileRoad", "source": "csv", "path": str(csv_path),
                     "sha256": hashlib.sha256(csv_path.read_bytes()).hexdigest(), "rows": 3,
                     "x_first_m": -3.0, "x_last_m": 40.0, "speed_mps": 12.0}
    assert roads[-2].describe()["source"] == "arrays"


def test_cli_simulate_with_a_csv_road_writes_valid_metrics(tmp_path):
    road = tmp_path / "road.csv"
    road.write_text("x_m,left_m,right_m\n-5,0,0\n2,0,0\n3,0.01,0.005\n4,0,0\n20,0,0\n")
    out = tmp_path / "run"
    assert main(["simulate", "--road", str(road), "--duration", "0.5", "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["road"]["sha256"] == hashlib.sha256(road.read_bytes()).hexdigest()
    assert m["road"]["rows"] == 5 and m["road"]["x_last_m"] == 20.0


# --- issue 9: roads cover the whole run --------------------------------------------------------------

def test_csv_shorter_than_the_run_is_refused_naming_both_distances(tmp_path):
    p = tmp_path / "short.csv"
    p.write_text("x_m,left_m,right_m\n-3,0,0\n10,0.01,0\n")
    r = parse_road(str(p), speed_mps=10.0)
    r.check_run(1.0, 1e-3, 2.6)  # 10 m: covered
    with pytest.raises(ParameterError) as exc:
        r.check_run(3.0, 1e-3, 2.6)
    msg = str(exc.value)
    assert "short.csv" in msg and "ends at x = 10 m" in msg and "needs x up to 30 m" in msg and "1 s" in msg


def test_csv_start_behind_the_rear_axle_or_level():
    x = np.array([0.0, 10.0, 40.0])
    level = ProfileRoad(x, np.array([0.0, 0.01, 0.0]), np.zeros(3))
    level.check_run(3.0, 1e-3, 2.6)  # starts at height 0: level before its first point
    raised = ProfileRoad(x, np.array([0.02, 0.01, 0.0]), np.zeros(3))
    with pytest.raises(ParameterError, match=r"starts at x = 0 m .* rear wheels start at x = -2.6 m"):
        raised.check_run(3.0, 1e-3, 2.6)
    behind = ProfileRoad(np.array([-2.6, 10.0, 40.0]), np.array([0.02, 0.01, 0.0]), np.zeros(3))
    behind.check_run(3.0, 1e-3, 2.6)


@pytest.mark.parametrize("road_class,seed", [("C", 0), ("E", 7), ("H", 123)])
def test_iso_road_starts_level_under_every_wheel(road_class, seed):
    r = ISO8608Road(road_class, seed=seed)
    for wb in (0.0, 2.6, 3.7):
        d, v = r.corner_inputs(np.array([0.0]), wb)
        assert np.all(d == 0.0) and np.all(v == 0.0), (wb, d, v)
    # and it is really ramped in: heights grow from 0 over ramp_m, with the slope d(w h)/dx
    x = np.linspace(0.001, 30.0, 4001)
    left, _ = r.profile(x)
    assert np.abs(left[x < 1.0]).max() < 0.02 * np.abs(left[x > r.ramp_m]).max()
    eps = 1e-7
    fd = (r.profile(x + eps)[0] - r.profile(x - eps)[0]) / (2 * eps)
    off_grid = np.abs(x / r.dx_m - np.round(x / r.dx_m)) > 1e-3
    np.testing.assert_allclose(r.slope(x)[0][off_grid], fd[off_grid], atol=1e-6)


def test_iso_road_psd_matches_iso8608_and_does_not_end():
    # A 150 s run at 20 m/s: 3000 m. The road under every wheel past 600 m must have ISO 8608's
    # class C displacement PSD, Gd(n) = 256e-6 m^3 (n / 0.1)^-2 (ISO 8608, Table; written out here
    # as the independent reference), within 25 % in each octave band from 0.04 to 5.12 cycle/m.
    # (Welch, 100 m segments, ~47 of them: about 10 % scatter in the lowest band.)
    v, dt, duration = 20.0, 1e-3, 150.0
    r = parse_road("iso8608:C", speed_mps=v, seed=3, duration_s=duration)
    assert r.length_m >= v * duration
    r.check_run(duration, dt, 2.6)
    t = np.arange(0.0, duration, dt)
    d, _ = r.corner_inputs(t, 2.6)
    past = v * t >= 600.0
    edges = 0.04 * 2.0 ** np.arange(8)
    for c in range(4):
        f, p = sps.welch(d[past, c], fs=1 / dt, nperseg=int(100.0 / v / dt))
        n, g = f / v, p * v  # temporal -> spatial PSD
        for lo, hi in zip(edges[:-1], edges[1:], strict=True):
            b = (n >= lo) & (n < hi)
            ratio = g[b].mean() / np.mean(256e-6 * (n[b] / 0.1) ** -2)
            assert 0.75 < ratio < 1.33, (c, lo, ratio)


def test_iso_road_does_not_depend_on_its_length_and_refuses_a_run_past_it():
    x = np.linspace(0.0, 600.0, 30001)
    a, b, c = (ISO8608Road("C", seed=5, length_m=length) for length in (600.0, 5000.0, None))
    assert np.array_equal(a.profile(x)[0], b.profile(x)[0]) and np.array_equal(a.profile(x)[1], c.profile(x)[1])
    with pytest.raises(ParameterError) as exc:
        a.check_run(61.0, 1e-3, 2.6)  # 600 m road, 61 s at 10 m/s
    assert "600 m long" in str(exc.value) and "needs x up to 610 m" in str(exc.value) and "60 s" in str(exc.value)
    a.check_run(60.0, 1e-3, 2.6)  # exactly its length
    with pytest.raises(ParameterError, match=r"length_m = 500 m long, but this run needs x up to 1200 m .*25 s"):
        parse_road("iso8608:C,length_m=500", speed_mps=20.0, duration_s=60.0).check_run(60.0, 1e-3, 2.6)
    sized = parse_road("iso8608:C", speed_mps=20.0, duration_s=60.0)
    assert sized.length_m == pytest.approx(20.0 * 60.0 + ISO_MARGIN_M)
    sized.check_run(60.0, 1e-3, 2.6)
    assert parse_road("iso8608:C,length_m=2000,dx_m=0.05,ramp_m=10", duration_s=60).length_m == 2000.0


@pytest.mark.parametrize("make,what", [
    (lambda: preset("mild", speed_mps=1e6, allow_implausible=True), "length_m = 5 m"),  # research: 1e6 m/s
    (lambda: BumpRoad(0.01, length_m=0.005, speed_mps=10.0), "length_m = 0.005 m"),
    (lambda: SineRoad(0.01, wavelength_m=0.04, speed_mps=10.0), "wavelength_m = 0.04 m"),
    (lambda: StepRoad(0.05, ramp_m=0.05, speed_mps=20.0), "ramp_m = 0.05 m"),
    (lambda: StepRoad(-0.05, length_m=0.04, ramp_m=0.2, speed_mps=10.0), "length_m = 0.04 m"),
    (lambda: ISO8608Road("C", speed_mps=60.0), "1/n_max = 0.1 m"),
    (lambda: ISO8608Road("C", ramp_m=0.05, speed_mps=20.0), "ramp_m = 0.05 m"),
])
def test_features_shorter_than_the_road_step_are_refused(make, what):
    road = make()
    dt = 1e-3
    with pytest.raises(ParameterError) as exc:
        road.check_run(1.0, dt, 2.6)
    msg = str(exc.value)
    step = road.speed_mps * dt
    assert what in msg and f"= {step:g} m" in msg, msg
    # the limits it quotes are safe to use
    dt_ok = float(re.search(r"use dt <= ([0-9.e+-]+) s", msg).group(1))
    road.check_run(round(1.0 / dt_ok) * dt_ok, dt_ok, 2.6)  # about 1 s, a whole number of those steps
    v_ok = float(re.search(r"speed_mps <= ([0-9.e+-]+) m/s", msg).group(1))
    dataclasses.replace(road, speed_mps=v_ok).check_run(1.0, dt, 2.6)


def test_default_roads_pass_their_own_checks():
    for r in (preset("mild"), preset("malevolent"), parse_road("iso8608:C", duration_s=10),
              parse_road("iso8608:C", speed_mps=20, duration_s=60), parse_road("step:height_m=-0.05,length_m=0.5"),
              parse_road("sine:amplitude_m=0.01,wavelength_m=8"), parse_road("bump:height_m=0.05,length_m=3")):
        r.check_run(3.0, 1e-3, 2.6)


def test_study_iso_road_takes_the_generator_keys():
    r = make_road({"kind": "iso8608", "road_class": "D", "ramp_m": 10.0, "dx_m": 0.05, "n_max": 5.0})
    assert (r.ramp_m, r.dx_m, r.n_max, r.length_m) == (10.0, 0.05, 5.0, None)


# --- issue 9: bad specs, files and speeds: one clean line, before any work -------------------------

BAD_SPECS = [
    ("bump:", "bump keys: height_m, length_m, start_m, side, speed_mps"),
    ("bump", "bump keys:"),
    ("bump:height_m=", "height_m has no value"),
    ("bump:height_m=0.05,lenght_m=3", "unknown key 'lenght_m'; bump keys: height_m, length_m"),
    ("bump:height_m=0.05,height_m=0.1", "height_m is given twice"),
    ("bump:height_m=0.05,", "'' must be key=value"),
    ("bump:height_m=high", "height_m = 'high' must be a number"),
    ("bump:height_m=nan", "road.height_m = nan"),
    ("bump:length_m=3", "height_m is required"),
    ("sine:side=up", "road.side = 'up': must be one of both, left, right"),
    ("sine:wavelength_m=3", "amplitude_m is required"),
    ("step:height_m=0.1,ramp_m=0", "road.ramp_m = 0.0"),
    ("iso8608:", "give the class first, iso8608:A..H"),
    ("iso8608:C,seed=3", "unknown key 'seed'; iso8608 keys: length_m, dx_m, ramp_m, n_min, n_max"),
    ("iso8608:C,length_m=", "length_m has no value"),
    ("iso8608:C,length_m=-5", "road.length_m = -5.0"),
    ("iso8608:C,dx_m=0.1", "road.n_max = 10.0: must be <= 1/(2 dx_m) = 5"),
    ("iso8608:Q", "road.road_class = 'Q'"),
    ("mild:", "a preset takes one key"),
]


@pytest.mark.parametrize("spec,needle", BAD_SPECS)
def test_bad_spec_is_one_clean_error(spec, needle):
    with pytest.raises(ParameterError) as exc:
        parse_road(spec)
    assert needle in str(exc.value) and "\n" not in str(exc.value)
    assert "__init__" not in str(exc.value) and "keyword argument" not in str(exc.value)


SPEED_ROADS = ["mild", "malevolent", "iso8608:C", "bump:height_m=0.05", "sine:amplitude_m=0.01",
               "step:height_m=0.05", "{csv}"]


@pytest.mark.parametrize("speed", [0.0, -3.0, float("nan"), float("inf")])
@pytest.mark.parametrize("spec", SPEED_ROADS)
def test_bad_speed_refused_for_every_kind(tmp_path, spec, speed):
    csv_path = tmp_path / "r.csv"
    csv_path.write_text("x_m,left_m,right_m\n-3,0,0\n100,0,0\n")
    with pytest.raises(ParameterError, match=r"road\.speed_mps = (0\.0|-3\.0|nan|inf): must be a finite number > 0"):
        parse_road(spec.format(csv=csv_path), speed_mps=speed)


def test_speed_given_twice_is_refused():
    with pytest.raises(ParameterError, match="speed_mps is given in the spec and as the speed argument"):
        parse_road("bump:height_m=0.05,speed_mps=5", speed_mps=8.0)
    assert parse_road("bump:height_m=0.05,speed_mps=5").speed_mps == 5.0


@pytest.mark.parametrize("content,needle", [
    (b"x_m,left_m,right_m\n0,0,0\n1,\xe9,0\n", "is not UTF-8 text (byte 0xe9 at offset 27)"),
    (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", "is a binary file"),
    (b"\xef\xbb\xbfx_m,left_m,right_m\n-3,0,0\n40,0,0\n", None),  # a spreadsheet's BOM is fine
    (b"", "got '(empty file)'"),
    (b'x_m,left_m,right_m\n0,0,0\n"1,0,0\n', "line 3 has 1 fields"),  # an unclosed quote
])
def test_csv_encoding_and_binary(tmp_path, content, needle):
    p = tmp_path / "r.csv"
    p.write_bytes(content)
    if needle is None:
        assert parse_road(str(p)).describe()["rows"] == 2
        return
    with pytest.raises(ParameterError) as exc:
        parse_road(str(p))
    assert needle in str(exc.value) and str(p) in str(exc.value)


def _cli_cases(tmp_path):
    short = tmp_path / "short.csv"
    short.write_text("x_m,left_m,right_m\n-3,0,0\n10,0.01,0\n")
    latin = tmp_path / "latin.csv"
    latin.write_bytes(b"x_m,left_m,right_m\n0,0,0\n1,\xe9,0\n")
    binary = tmp_path / "bin.csv"
    binary.write_bytes(b"\x00\x01\x02\xff")
    ok = tmp_path / "ok.csv"
    ok.write_text("x_m,left_m,right_m\n-3,0,0\n100,0,0\n")
    cases = [([spec], needle) for spec, needle in BAD_SPECS]
    cases += [([str(short), "--duration", "3"], "ends at x = 10 m, but this run needs x up to 30 m"),
              ([str(latin)], "is not UTF-8 text"), ([str(binary)], "is a binary file"),
              (["iso8608:C,length_m=100", "--duration", "20"],
               "length_m = 100 m long, but this run needs x up to 200 m"),
              (["mild", "--speed", "1e6"], "--speed = 1000000.0: outside the plausible range 0.1 to 100 m/s"),
              (["bump:height_m=0.05,length_m=0.01"], "length_m = 0.01 m spans fewer than 5 steps"),
              (["mild", "--duration", "-1"], "duration = -1.0: must be"),
              (["mild", "--dt", "0"], "dt = 0.0: must be")]
    for spec in SPEED_ROADS:
        for speed in ("0", "-1", "nan", "inf"):
            cases.append(([spec.format(csv=ok), "--speed", speed], "--speed = "))
    return cases


def test_cli_bad_roads_one_line_exit2_nothing_written(tmp_path, capsys):
    for k, (road_args, needle) in enumerate(_cli_cases(tmp_path)):
        out = tmp_path / f"out{k}"
        code = main(["simulate", "--road", *road_args, "--out", str(out)])
        err = capsys.readouterr().err
        lines = err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and lines[0].startswith("suspension: error:"), (road_args, err)
        assert needle in lines[0], (road_args, err)
        assert not out.exists()
    assert not any(p.name.startswith(".out") for p in tmp_path.iterdir())


@pytest.mark.parametrize("road", ["bump:height_m=", "{short}"])
def test_cli_subprocess_bad_road(tmp_path, road):
    short = tmp_path / "short.csv"
    short.write_text("x_m,left_m,right_m\n-3,0,0\n10,0.01,0\n")
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "suspension.cli", "simulate", "--road", road.format(short=short),
                        "--out", str(out)], capture_output=True, text=True)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and lines[0].startswith("suspension: error:"), r.stderr
    assert not out.exists()


def test_cli_iso_road_is_sized_to_the_run(tmp_path):
    out = tmp_path / "run"
    assert main(["simulate", "--road", "iso8608:C", "--speed", "20", "--duration", "0.5", "--out", str(out)]) == 0
    d = json.loads((out / "metrics.json").read_text())["road"]
    assert d["length_m"] == pytest.approx(20 * 0.5 + ISO_MARGIN_M) and d["road_class"] == "C"


def test_csv_feature_shorter_than_the_road_step_is_refused(tmp_path):
    # A 0.3 m cliff over 1 mm: no step of 1 cm sees it; independent reference: the deviation of a
    # step from its one-step average is half the step, 0.135 m here at the profile point.
    cliff = tmp_path / "cliff.csv"
    cliff.write_text("x_m,left_m,right_m\n-5,0,0\n10,0,0\n10.001,0.3,0.3\n80,0.3,0.3\n")
    with pytest.raises(ParameterError, match=r"changes by 0\.135 m .* one road step .* near x = 10 m"):
        parse_road(str(cliff)).check_run(3.0, 1e-3, 2.6)
    r = subprocess.run([sys.executable, "-m", "suspension.cli", "simulate", "--road", str(cliff), "--out",
                        str(tmp_path / "o")], capture_output=True, text=True)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "road step" in r.stderr
    assert not (tmp_path / "o").exists()


def test_csv_sampled_finely_or_smooth_passes_the_step_check():
    # A 5 cm long, 5 cm high 1 - cos bump sampled every millimetre (the shortest bump a BumpRoad
    # accepts at 10 m/s and 1 ms) and the shipped example road are resolved.
    x = np.arange(-5.0, 40.0, 0.001)
    s = (x - 10.0) / 0.05
    h = np.where((s >= 0) & (s <= 1), 0.025 * (1 - np.cos(2 * np.pi * s)), 0.0)
    ProfileRoad(x, h, h).check_run(3.0, 1e-3, 2.6)
    parse_road(str(Path(__file__).resolve().parents[1] / "examples" / "road.csv")).check_run(7.0, 1e-3, 2.6)


def test_preset_takes_its_speed_in_the_spec():
    assert parse_road("mild:speed_mps=20").speed_mps == 20.0
    assert parse_road("malevolent:speed_mps=5").height_m == 0.12
    for bad, needle in (("mild:speed=3", "one key"), ("mild:speed_mps=abc", "must be a number"),
                        ("mild:speed_mps=-1", "road.speed_mps")):
        with pytest.raises(ParameterError, match=needle):
            parse_road(bad)
    with pytest.raises(ParameterError, match="give it once"):
        parse_road("mild:speed_mps=20", speed_mps=10.0)


def test_fft_convolution_is_scipys_to_the_bit():
    # the ISO generator's convolution without scipy.signal: the same FFT length, the same numbers
    import scipy.fft as sf
    from scipy.signal import fftconvolve

    from suspension.model.road import fft_convolve_valid, next_fast_len_real

    assert [next_fast_len_real(n) for n in range(1, 5000)] == [sf.next_fast_len(n, True) for n in range(1, 5000)]
    for n in (196607, 196608, 262145, 1_000_003):
        assert next_fast_len_real(n) == sf.next_fast_len(n, True)
    rng = np.random.default_rng(5)
    for na, nk in ((131072, 65537), (4000, 1001), (5000, 5000), (777, 2)):
        a, k = rng.standard_normal(na), rng.standard_normal(nk)
        np.testing.assert_array_equal(fft_convolve_valid(a, k), fftconvolve(a, k, mode="valid"))


def test_a_sweep_worker_does_not_import_scipy_signal():
    # ~1 s of every cold worker's start went to importing scipy.signal (ISO roads, the Wk design)
    import subprocess
    import sys

    code = """
import sys
from suspension.studies.study import parse_study
from suspension.studies.sweep import chunk_task
study = parse_study({"study": {"duration_s": 0.05, "chunk_size": 2},
                     "parameters": {"road.kind": "iso8608", "road.road_class": "C", "road.seed": [0, 1]}})
task = chunk_task(study, 0)
for name in [m for m in sys.modules if m.startswith("scipy.signal")]:
    del sys.modules[name]  # the parent designs the Wk filter; a worker starts without it
from suspension.studies.sweep import run_chunk
rows = run_chunk(task)
print(len(rows), rows[0]["status"], any(m.startswith("scipy.signal") for m in sys.modules))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True)
    assert out.stdout.split() == ["2", "ok", "False"]
