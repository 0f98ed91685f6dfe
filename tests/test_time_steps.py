"""Issue 20.10: a run ends at the time asked. A duration that is not a whole number of steps is
refused in every entry point, naming both values and the nearest durations that are; a duration
that is one ends exactly there, as ``metrics.json`` says, and a CSV road that reaches
``speed x duration`` covers it.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from suspension import cli
from suspension.actuators.base import IdealActuator
from suspension.exceptions import ParameterError
from suspension.model.params import Config, VehicleParams
from suspension.model.road import ProfileRoad, preset
from suspension.simulation.engine import simulate, validate_batch
from suspension.simulation.run import simulate_fused, simulate_stepped
from suspension.studies.compare import compare
from suspension.studies.study import parse_study
from suspension.validation import check_whole_steps

MILD = preset("mild")
V = VehicleParams()


def _cli(capsys, *argv):
    try:
        rc = cli.main(list(argv))
    except SystemExit as exc:
        rc = exc.code
    cap = capsys.readouterr()
    return rc, cap.out, [line for line in cap.err.splitlines() if line.strip()]


@pytest.mark.parametrize("duration,dt,near", [
    (0.3, 0.0007, "0.2996 s (428 steps) or 0.3003 s (429 steps)"),  # before: ran to 0.3003 s
    (1.0005, 0.001, "1 s (1000 steps) or 1.001 s (1001 steps)"),  # before: stopped at 1.000 s
    (0.0015, 0.001, "0.001 s (1 steps) or 0.002 s (2 steps)"),
])
def test_a_duration_between_two_steps_is_refused_naming_both_and_the_nearest(duration, dt, near):
    with pytest.raises(ParameterError) as exc:
        check_whole_steps(duration, dt)
    msg = str(exc.value)
    assert msg.startswith(f"duration = {duration:g} s is not a whole number of steps of dt = {dt:g} s")
    assert msg.endswith(near)


@pytest.mark.parametrize("duration,dt,steps", [(0.3, 0.001, 300), (3.0, 0.001, 3000), (1.0, 0.0004, 2500),
                                               (0.3003, 0.0007, 429), (27.0, 0.003, 9000), (0.05, 0.00025, 200)])
def test_whole_numbers_of_steps_pass_despite_floating_point(duration, dt, steps):
    assert check_whole_steps(duration, dt) == steps  # 0.3 / 0.001 is 299.99999999999994


ENTRY_POINTS = {
    "engine.simulate": lambda: simulate(V, MILD, duration_s=0.3, dt_s=0.0007),
    "engine.simulate (own controller)": lambda: simulate(V, MILD, lambda o, c: np.zeros((1, 4)), duration_s=0.3,
                                                         dt_s=0.0007),
    "validate_batch": lambda: validate_batch(V, MILD, duration_s=0.3, dt_s=0.0007),
    "simulate_stepped": lambda: simulate_stepped(V, MILD, lambda o, c: np.zeros((1, 4)), IdealActuator(),
                                                 duration_s=0.3, dt_s=0.0007),
    "simulate_fused": lambda: simulate_fused(V, MILD, None, IdealActuator(), duration_s=0.3, dt_s=0.0007),
    "compare": lambda: compare(Config(), ["passive"], MILD, duration_s=0.3, dt_s=0.0007),
    "parse_study": lambda: parse_study({"study": {"duration_s": 0.3, "dt_s": 0.0007},
                                        "parameters": {"road.height_m": 0.02}}),
    "Road.check_run": lambda: MILD.check_run(0.3, 0.0007, 2.6),
}


@pytest.mark.parametrize("entry", list(ENTRY_POINTS))
def test_every_entry_point_refuses_it(entry):
    with pytest.raises(ParameterError, match=r"0\.3 s is not a whole number of steps of .*0\.0007 s"):
        ENTRY_POINTS[entry]()


@pytest.mark.parametrize("command", [
    ["simulate", "--road", "mild"],
    ["compare", "--controllers", "passive", "--road", "mild"],
])
def test_the_cli_refuses_it_before_any_work_naming_its_options(tmp_path, capsys, command):
    out = tmp_path / "out"
    rc, _, err = _cli(capsys, *command, "--duration", "0.3", "--dt", "0.0007", "--out", str(out))
    assert rc == 2 and len(err) == 1 and not out.exists()
    assert err[0] == ("suspension: error: --duration = 0.3 s is not a whole number of steps of --dt = 0.0007 s"
                      " (428.571 steps); the nearest durations that are: 0.2996 s (428 steps) or 0.3003 s (429 steps)")


def test_a_study_says_its_own_fields(capsys, tmp_path):
    study = tmp_path / "s.toml"
    study.write_text('[study]\nduration_s = 1.0005\n[parameters]\n"road.height_m" = 0.02\n')
    rc, _, err = _cli(capsys, "sweep", str(study), "--out", str(tmp_path / "o"), "--workers", "1")
    assert rc == 2 and not (tmp_path / "o").exists()
    assert "study.duration_s = 1.0005 s is not a whole number of steps of study.dt_s = 0.001 s" in err[0]


def test_a_run_ends_at_the_duration_metrics_json_records(tmp_path, capsys):
    out = tmp_path / "out"
    rc, _, _ = _cli(capsys, "simulate", "--road", "mild", "--duration", "0.3003", "--dt", "0.0007", "--quiet",
                    "--format", "npz", "--out", str(out))
    assert rc == 0
    m = json.loads((out / "metrics.json").read_text())
    from suspension.simulation.results import load_npz

    t = load_npz(out / "timeseries.npz").time_s
    assert m["duration_s"] == 0.3003 and t.size == 430 and t[-1] == pytest.approx(0.3003, rel=1e-12)


def _csv(tmp_path, end_m: float):
    p = tmp_path / "road.csv"
    x = np.linspace(-5.0, end_m, 2001)
    p.write_text("x_m,left_m,right_m\n" + "".join(f"{float(a)!r},0.0,0.0\n" for a in x))
    return p


def test_the_csv_road_end_rule_holds_for_the_time_actually_run(tmp_path, capsys):
    """A CSV road ending at 3 m covers 0.3 s at 10 m/s. Before, --duration 0.3 --dt 0.0007 passed its
    end check (3 m) and ran to 0.3003 s, 3 mm past the road; now the run is either refused or is the
    one the check was made for."""
    road = _csv(tmp_path, 3.0)
    rc, _, err = _cli(capsys, "simulate", "--road", str(road), "--duration", "0.3", "--dt", "0.0007", "--out",
                      str(tmp_path / "a"))
    assert rc == 2 and "not a whole number of steps" in err[0]
    rc, _, err = _cli(capsys, "simulate", "--road", str(road), "--duration", "0.3003", "--dt", "0.0007", "--out",
                      str(tmp_path / "b"))
    assert rc == 2 and "ends at x = 3 m, but this run needs x up to 3.003 m" in err[0]
    rc, _, _ = _cli(capsys, "simulate", "--road", str(road), "--duration", "0.2996", "--dt", "0.0007", "--quiet",
                    "--out", str(tmp_path / "c"))
    assert rc == 0
    res = simulate(V, ProfileRoad.from_csv(road), duration_s=0.3, dt_s=0.001)
    assert res.time_s[-1] * 10.0 <= 3.0 * (1 + 1e-12)  # the last sample is on the road
