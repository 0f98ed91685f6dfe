"""The frequency response against closed forms and scipy on the same closed loop, and the
``frequency`` command: files, columns, provenance and refusals before any work."""

import csv
import json

import numpy as np
import pytest
import scipy.linalg

from shared import design_cache_dir
from suspension.analysis.closedloop import closed_loop
from suspension.analysis.frequency import OUTPUTS, frequency_grid, frequency_response
from suspension.cli import main
from suspension.controllers.statefbk import lqr_gain
from suspension.exceptions import ParameterError
from suspension.model.params import CORNERS, VehicleParams


def test_passive_near_dc_the_body_follows_the_least_squares_plane_of_one_lifted_corner():
    # Equal corner stiffnesses on a rectangle: a lift at one corner is the body plane plus a warp
    # (+-1/4 at the corners), which the plane cannot follow; at DC the body takes the plane.
    for k, corner in enumerate(CORNERS):
        fr = frequency_response(None, input_corner=corner, fmin_hz=1e-3, fmax_hz=1.0, points=3)
        w2 = (2 * np.pi * 1e-3) ** 2
        body = fr.magnitude[0, 0, :4] / w2 * np.cos(np.radians(fr.phase_deg[0, 0, :4] - 180.0))
        warp = np.array([1.0, -1.0, -1.0, 1.0]) * np.array([1.0, -1.0, -1.0, 1.0])[k] / 4
        np.testing.assert_allclose(body, np.eye(4)[k] - warp, atol=1e-5)


@pytest.mark.parametrize("corner", ["FR", "RL"])
def test_lqr_response_equals_the_resolvent_of_the_closed_loop(corner):
    K = lqr_gain()
    fr = frequency_response(None, K[None], input_corner=corner, fmin_hz=0.2, fmax_hz=25.0, points=60,
                            names=["lqr"])
    sys = closed_loop(None, K)
    A, B, C, D = (np.asarray(m) for m in (sys.A, sys.B, sys.C, sys.D))
    j = CORNERS.index(corner)
    # C (sI - A)^-1 B + D by a dense solve at each frequency (scipy), not python-control's evaluation
    H = np.stack([C @ scipy.linalg.solve(2j * np.pi * f * np.eye(14) - A, B[:, j]) + D[:, j]
                  for f in fr.frequency_hz])
    for k, name in enumerate(OUTPUTS):
        h = H[:, k]
        np.testing.assert_allclose(fr.magnitude[0, :, k], np.abs(h), rtol=1e-9, err_msg=name)
        # unwrapped: equal to the principal angle modulo 360, and continuous along frequency
        d = (fr.phase_deg[0, :, k] - np.degrees(np.angle(h)) + 180.0) % 360.0 - 180.0
        np.testing.assert_allclose(d, 0.0, atol=1e-7, err_msg=name)
        assert np.all(np.abs(np.diff(fr.phase_deg[0, :, k])) < 180.0)


def test_rules_stack_in_the_table_and_the_grid_is_log_spaced():
    gains = np.stack([lqr_gain(), 0.5 * lqr_gain()])
    fr = frequency_response(None, gains, fmin_hz=1.0, fmax_hz=100.0, points=3, rules=np.array([[1] * 4, [0] * 4]))
    t = fr.table()
    assert list(t)[:2] == ["rule", "frequency_hz"] and len(t) == 2 + 2 * len(OUTPUTS)
    assert t["rule"].tolist() == [1, 1, 1, 2, 2, 2]
    np.testing.assert_allclose(t["frequency_hz"], [1.0, 10.0, 100.0] * 2, rtol=1e-12)
    np.testing.assert_array_equal(t["deflection_RR"][3:], fr.magnitude[1, :, OUTPUTS.index("deflection_RR")])
    np.testing.assert_allclose(frequency_grid(0.1, 30.0, 5), np.geomspace(0.1, 30.0, 5))


@pytest.mark.parametrize("kw, match", [
    ({"fmin_hz": 0.0}, "--fmin-hz = 0.0"), ({"fmin_hz": 5.0, "fmax_hz": 5.0}, "--fmax-hz = 5.0: must be >"),
    ({"points": 1}, "--points = 1"), ({"points": 10 ** 6}, "--points"), ({"points": 2.5}, "--points"),
    ({"input_corner": "XX"}, "--input = 'XX'"), ({"fmax_hz": float("nan")}, "--fmax-hz"),
])
def test_frequency_response_refuses_bad_options(kw, match):
    with pytest.raises(ParameterError, match=match):
        frequency_response(None, **kw)


def test_an_unstable_loop_is_refused():
    from suspension.model.plant import FullCar

    K = np.hstack([1e6 * FullCar().D, np.zeros((4, 7))])[None]
    with pytest.raises(ParameterError, match="not stable"):
        frequency_response(None, K, points=3)


def _read_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def test_frequency_command_writes_csv_png_json(tmp_path, capsys):
    out = tmp_path / "lqr"
    argv = ["frequency", "--controller", "lqr", "--input", "RR", "--fmin-hz", "0.5", "--fmax-hz", "20",
            "--points", "7", "--out", str(out)]
    assert main(argv) == 0
    assert sorted(p.name for p in out.iterdir() if p.name[0] != ".") == ["frequency.csv", "frequency.json",
                                                                          "frequency.png"]
    cols = _read_csv(out / "frequency.csv")
    assert list(cols) == ["frequency_hz"] + [n for name in OUTPUTS for n in (name, f"{name}_phase_deg")]
    ref = frequency_response(VehicleParams(), lqr_gain()[None], input_corner="RR", fmin_hz=0.5, fmax_hz=20.0,
                             points=7)
    for k, name in enumerate(OUTPUTS):
        np.testing.assert_array_equal(cols[name], ref.magnitude[0, :, k])
        np.testing.assert_array_equal(cols[f"{name}_phase_deg"], ref.phase_deg[0, :, k])
    meta = json.loads((out / "frequency.json").read_text())
    assert meta["argv"] == argv and meta["controller"] == "lqr" and meta["input_corner"] == "RR"
    assert meta["units"]["body_accel_FL"] == "(m/s^2)/m" and meta["units"]["tyre_deflection_RL"] == "m/m"
    assert [m["label"] for m in meta["modes"]][:3] == ["heave", "pitch", "roll"]
    assert meta["loops"][0]["peaks"]["deflection_RR"]["peak"] == pytest.approx(ref.peaks()["deflection_RR"]["peak"])
    printed = capsys.readouterr().out
    assert "frequency.csv" in printed and "passive: peak body_accel_RR" in printed and "lqr: peak" in printed


def test_frequency_command_fuzzy_design_rule_by_rule(tmp_path, tmp_path_factory, monkeypatch, capsys):
    from suspension import Config
    from suspension.design import DesignCache
    from suspension.registry import design_for

    cache = design_cache_dir(tmp_path_factory)  # shared with the other test modules
    monkeypatch.setenv("SUSPENSION_CACHE", str(cache))
    design = design_for("fuzzy-hinf", Config(), cache=DesignCache(cache))
    out = tmp_path / "fuzzy"
    assert main(["frequency", "--controller", "fuzzy-hinf", "--points", "4", "--out", str(out)]) == 0
    cols = _read_csv(out / "frequency.csv")
    assert list(cols)[:2] == ["rule", "frequency_hz"]
    assert cols["rule"].tolist() == np.repeat(np.arange(1, 17), 4).tolist()
    rule9 = frequency_response(None, design.gains[8:9], points=4)
    np.testing.assert_array_equal(cols["body_accel_FR"][32:36], rule9.magnitude[0, :, 0])
    meta = json.loads((out / "frequency.json").read_text())
    assert meta["design_sha256"] == design.source_sha256 or meta["design_sha256"] is None
    assert [lp["lambda"] for lp in meta["loops"]] == design.rules.astype(int).tolist()
    assert "16 rules" in capsys.readouterr().out


@pytest.mark.parametrize("extra, match", [
    (["--fmin-hz", "10", "--fmax-hz", "1"], "--fmax-hz = 1.0: must be > --fmin-hz"),
    (["--points", "1"], "--points = 1"),
    (["--points", "1000000"], "--points = 1000000"),
    (["--input", "XX"], "invalid choice: 'XX'"),
    (["--controller", "backstepping"], "invalid choice: 'backstepping'"),
    (["--preset", "paper"], "--controller passive takes no LMI design"),
    (["--config", "/nonexistent.toml"], "nonexistent"),
    (["--config", "{latin1}"], "not UTF-8"),
    (["--controller", "lqr", "--design", "{latin1}"], "--controller lqr takes no LMI design"),
    (["--controller", "fuzzy-hinf", "--design", "{latin1}", "--preset", "paper"], "give one or the other"),
    (["--out", "/dev/null/x"], "'/dev/null' is not a folder"),
])
def test_frequency_command_refuses_before_any_work(tmp_path, capsys, extra, match):
    out = tmp_path / "never"
    latin1 = tmp_path / "latin1.toml"
    latin1.write_bytes(b'[vehicle]\n# d\xe9faut\n')
    extra = [a.format(latin1=latin1) for a in extra]
    try:
        code = main(["frequency", "--out", str(out), *extra])
    except SystemExit as exc:  # argparse's own refusals (choices) exit from the parser
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert err.startswith("suspension: error: ") and match in err and err.count("\n") == 1
    assert not out.exists()
