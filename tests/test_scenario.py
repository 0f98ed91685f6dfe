"""One scenario record (issue 21.1): a study row is the ``simulate`` run of the same scenario; a
study sets presets, design files, LQR/backstepping gains and ``[design]`` overrides and zips
parameters; ``sweep --config`` sets the base; ``compare`` lists a controller twice under labels;
one design-plant rule; every bad input one error before any work.

Only the shipped designs of the default car are used (no LMI solve)."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from shared import design_cache_dir
from suspension.cli import main
from suspension.exceptions import ParameterError
from suspension.model.params import Config, VehicleParams
from suspension.scenario import ControllerChoice, make_scenario, parse_controller_choices
from suspension.simulation.metrics import metrics
from suspension.studies.study import design_plant, parse_study, row_scenario
from suspension.studies.sweep import run_chunk, run_study

DURATION = 0.5
STUDY = f"""
[study]
name = "presets and weights"
duration_s = {DURATION}
chunk_size = 8

[parameters]
controller = ["fuzzy-hinf", "lqr"]
inner = "arc"
preset = ["paper", "balanced"]
"lqr.force_ref_n" = [500.0, 2000.0]
"road.kind" = "bump"
"road.height_m" = 0.05
"""


@pytest.fixture(autouse=True)
def _cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("SUSPENSION_CACHE", str(design_cache_dir(tmp_path_factory)))


def _same(row: dict, m: dict, rel: float = 1e-9) -> None:
    """Every metric the row and the run both have, equal to rounding (the batched compiled path
    against the recorded run)."""
    shared = [k for k in m if k in row and isinstance(m[k], (int, float))]
    assert len(shared) > 50, shared
    for k in shared:
        assert row[k] == pytest.approx(m[k], rel=rel, abs=1e-12), k


def _number(text: str):
    if text in ("", "True", "False"):
        return {"": None, "True": True, "False": False}[text]
    try:
        return float(text)
    except ValueError:
        return text


def _csv(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return [{k: _number(v) for k, v in r.items()} for r in csv.DictReader(fh)]


def test_a_study_of_presets_and_lqr_weights_equals_simulate_row_by_row(tmp_path, capsys):
    study = parse_study(tomllib.loads(STUDY))
    assert len(study.scenarios) == 8 and set(study.swept) == {"controller", "preset", "lqr.force_ref_n"}
    table = _csv(run_study(study, tmp_path / "sweep", executor="serial", progress=False))
    assert len(table) == 8
    # the paper and the default design are two controllers: their rows differ
    fuzzy = {r["in.preset"]: r for r in table if r["in.controller"] == "fuzzy-hinf" and r["in.lqr.force_ref_n"] == 500}
    assert fuzzy["paper"]["rms_body_accel_FR"] != fuzzy["balanced"]["rms_body_accel_FR"]
    lqr = {r["in.lqr.force_ref_n"]: r for r in table if r["in.controller"] == "lqr" and r["in.preset"] == "paper"}
    assert lqr[2000.0]["rms_force_FR"] > lqr[500.0]["rms_force_FR"]  # a cheaper force: the LQR pushes harder
    for row in table:
        s = study.scenarios[int(row["scenario"])]
        assert row["status"] == "ok"
        # the same scenario record, run alone and recorded (engine.simulate)
        _same(row, metrics(row_scenario(study, s).run()))
        assert row["design_certified_for_plant"] is (True if s["controller"] == "fuzzy-hinf" else None)
    # and the command line's simulate of the same scenario: a config with the row's [lqr], --preset
    for row in (fuzzy["paper"], lqr[2000.0]):
        s = study.scenarios[int(row["scenario"])]
        cfg = tmp_path / f"lqr-{row['scenario']}.toml"
        cfg.write_text(f"[lqr]\nforce_ref_n = {s['lqr.force_ref_n']}\n")
        out = tmp_path / f"sim-{row['scenario']}"
        argv = ["simulate", "--config", str(cfg), "--controller", s["controller"], "--inner", "arc",
                "--road", "bump:height_m=0.05", "--duration", str(DURATION), "--out", str(out), "--quiet"]
        if s["controller"] == "fuzzy-hinf":
            argv += ["--preset", s["preset"]]
        assert main(argv) == 0, capsys.readouterr().err
        sim = json.loads((out / "metrics.json").read_text())
        _same(row, sim["metrics"])
        if s["controller"] == "fuzzy-hinf":
            assert sim["design"]["preset"] == s["preset"] and sim["design_certified_for_plant"] is True


def test_a_row_that_changes_the_car_runs_the_base_design_and_says_it_is_not_certified_for_it():
    study = parse_study({"study": {"duration_s": DURATION},
                         "parameters": {"controller": "fuzzy-hinf", "preset": "paper", "inner": "ideal",
                                        "vehicle.sprung_mass_kg": [1300.0, 1500.0], "road.height_m": 0.05}})
    assert design_plant(study).vehicle == VehicleParams()  # the swept mass is not the design plant's
    rows = run_chunk(study, 0)
    assert [r["design_certified_for_plant"] for r in rows] == [True, False]
    heavy = row_scenario(study, study.scenarios[1])
    assert heavy.design_certified_for_plant is False and heavy.config.vehicle.sprung_mass_kg == 1500.0
    assert heavy.controller_config.vehicle == VehicleParams()  # the controller is made for the design plant
    _same(rows[1], metrics(heavy.run()))
    # the same rule where there is no row: a design file is made for the command's car, or refused
    from suspension.design import DesignCache

    ctrl = ControllerChoice("fuzzy-hinf", preset="paper")
    design = make_scenario(Config(), controller=ctrl, road="mild").build_controller(
        cache=DesignCache.from_environment())
    assert design.design_preset == "paper"


def test_zipped_parameters_vary_together():
    s = parse_study({"parameters": {"vehicle.spring_front_npm+vehicle.damper_front_nspm": [[16000, 1000],
                                                                                           [20000, 1400]],
                                    "road.height_m": [0.02, 0.05]}})
    pairs = [(x["vehicle.spring_front_npm"], x["vehicle.damper_front_nspm"], x["road.height_m"]) for x in s.scenarios]
    assert pairs == [(16000, 1000, 0.02), (16000, 1000, 0.05), (20000, 1400, 0.02), (20000, 1400, 0.05)]
    assert set(s.swept) == {"vehicle.spring_front_npm", "vehicle.damper_front_nspm", "road.height_m"}
    mc = parse_study({"study": {"kind": "montecarlo", "samples": 20, "seed": 2},
                      "parameters": {"vehicle.spring_front_npm+vehicle.damper_front_nspm": [[16000, 1000],
                                                                                            [20000, 1400]],
                                     "road.height_m": 0.02}})
    drawn = {(x["vehicle.spring_front_npm"], x["vehicle.damper_front_nspm"]) for x in mc.scenarios}
    assert drawn == {(16000, 1000), (20000, 1400)}  # a pair is drawn, never a mix
    # a table written as TOML tables is the same as dotted names
    text = '[parameters]\ncontroller = "lqr"\nroad.height_m = 0.02\n[parameters.lqr]\nforce_ref_n = [500.0, 900.0]\n'
    nested = parse_study(tomllib.loads(text))
    assert [x["lqr.force_ref_n"] for x in nested.scenarios] == [500.0, 900.0]


def test_design_overrides_and_backstepping_gains_reach_the_row_config():
    s = parse_study({"parameters": {"controller": ["backstepping", "fuzzy-hinf"], "backstepping.c1": [8.0, 12.0],
                                    "design.delta_m": 0.015, "design.membership.high_m": 0.07,
                                    "road.height_m": 0.02}})
    sc = row_scenario(s, s.scenarios[1])
    assert sc.controller.name == "backstepping" and sc.config.backstepping.c1 == 12.0
    assert sc.config.design.to_dict() == {"delta_m": 0.015, "membership": {"high_m": 0.07}}
    from suspension.studies.study import controller_key

    keys = {controller_key(x) for x in s.scenarios}
    assert len(keys) == 3  # two backstepping gains, one fuzzy-hinf design: three controllers to build


def test_sweep_config_sets_the_base(tmp_path, capsys):
    cfg_path = tmp_path / "car.toml"
    cfg_path.write_text("[vehicle]\nsprung_mass_kg = 1450.0\n[lqr]\nforce_ref_n = 700.0\n")
    study_path = tmp_path / "s.toml"
    study_path.write_text(f'[study]\nduration_s = {DURATION}\n[parameters]\ncontroller = "lqr"\ninner = "arc"\n'
                          '"road.height_m" = [0.03, 0.05]\n')
    out = tmp_path / "sweep"
    assert main(["sweep", str(study_path), "--config", str(cfg_path), "--workers", "1", "--out", str(out),
                 "--quiet"]) == 0, capsys.readouterr().err
    rows = _csv(out / "results.csv")
    meta = json.loads((out / "study.json").read_text())
    assert meta["provenance"]["config"]["vehicle"]["sprung_mass_kg"] == 1450.0
    assert meta["provenance"]["config"]["lqr"]["force_ref_n"] == 700.0
    for row, height in zip(rows, (0.03, 0.05), strict=True):
        sim = tmp_path / f"sim-{height}"
        assert main(["simulate", "--config", str(cfg_path), "--controller", "lqr", "--inner", "arc", "--road",
                     f"bump:height_m={height}", "--duration", str(DURATION), "--out", str(sim), "--quiet"]) == 0
        _same(row, json.loads((sim / "metrics.json").read_text())["metrics"])
    # the study's own value goes over the config's
    over = parse_study({"study": {"duration_s": DURATION}, "parameters": {"controller": "lqr", "road.height_m": 0.03,
                                                                          "lqr.force_ref_n": 900.0}},
                       base=Config.from_dict({"vehicle": {"sprung_mass_kg": 1450.0}, "lqr": {"force_ref_n": 700.0}}))
    sc = row_scenario(over, over.scenarios[0])
    assert (sc.config.lqr.force_ref_n, sc.config.vehicle.sprung_mass_kg) == (900.0, 1450.0)
    # a chunk made with another base is not reused: the same study without --config recomputes it
    assert main(["sweep", str(study_path), "--workers", "1", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "redoing chunk 0" in err and "config" in err
    # the one field that differs, not the whole configuration, per chunk
    line = next(ln for ln in err.splitlines() if "redoing chunk 0" in ln)
    assert "made with config = 'a base configuration (sweep --config)'; this study's is None" in line, line
    assert _csv(out / "results.csv")[0]["rms_body_accel_FR"] != rows[0]["rms_body_accel_FR"]


def test_compare_lists_a_controller_twice_under_labels(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["compare", "--controllers", "passive,paper=fuzzy-hinf@paper,fuzzy-hinf", "--road", "mild",
                 "--duration", str(DURATION), "--out", str(out), "--quiet"]) == 0, capsys.readouterr().err
    rows = {r["controller"]: r for r in _csv(out / "metrics.csv")}
    assert list(rows) == ["passive", "paper", "fuzzy-hinf"]
    prov = json.loads((out / "compare.json").read_text())
    assert prov["controller_choices"]["paper"] == {"controller": "fuzzy-hinf", "preset": "paper", "design_file": None}
    assert prov["design_by_controller"]["paper"]["preset"] == "paper"
    assert prov["design_by_controller"]["fuzzy-hinf"]["preset"] == "balanced"
    for label, extra in (("paper", ["--preset", "paper"]), ("fuzzy-hinf", [])):
        sim = tmp_path / f"sim-{label}"
        assert main(["simulate", "--controller", "fuzzy-hinf", *extra, "--road", "mild", "--duration",
                     str(DURATION), "--out", str(sim), "--quiet"]) == 0
        m = json.loads((sim / "metrics.json").read_text())["metrics"]
        assert {k: rows[label][k] for k in m if k in rows[label]} == pytest.approx(m, rel=1e-12)


def test_choices_parse():
    c = parse_controller_choices("passive, mine=hinf@clearance, fuzzy-hinf@paper")
    assert [(x.label, x.name, x.preset) for x in c] == [("passive", "passive", None), ("mine", "hinf", "clearance"),
                                                         ("fuzzy-hinf@paper", "fuzzy-hinf", "paper")]


# ------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("params,needle", [
    ({"lqr.bogus": 1.0}, "study: lqr.bogus: unknown parameter; lqr has accel_weight, deflection_ref_m"),
    ({"backstepping.c9": 1.0}, "study: backstepping.c9: unknown parameter; backstepping has c1, c2"),
    ({"design.bogus": 1.0, "controller": "fuzzy-hinf"}, "study: design.bogus: unknown parameter; design.<field> is"
                                                        " one of"),
    ({"bogus": 1.0}, "study: bogus: unknown parameter; names are controller, inner, preset, design"),
    ({"preset": ["paper", "sporty"], "controller": "fuzzy-hinf"},
     "study: preset = 'sporty': unknown preset; allowed: balanced, clearance, paper, physical"),
    ({"preset": "paper", "controller": ["passive", "lqr"]},
     "study: preset = 'paper': no scenario's controller takes an LMI design (controllers lqr, passive)"),
    ({"preset": "paper", "design": "d.json", "controller": "fuzzy-hinf"}, "a design file carries its own preset"),
    ({"vehicle.spring_front_npm+vehicle.damper_front_nspm": [[16000, 1000], [20000]]},
     "study: vehicle.spring_front_npm+vehicle.damper_front_nspm = [[16000, 1000], [20000]]: point 1 ([20000]) has"
     " 1 values; each point must be a list of 2 values, one for each of vehicle.spring_front_npm,"
     " vehicle.damper_front_nspm"),
    ({"vehicle.spring_front_npm+vehicle.damper_front_nspm": [16000, 1000]}, "point 0 (16000) is not a list"),
    ({"vehicle.spring_front_npm+vehicle.bogus": [[1, 2]]}, "study: vehicle.bogus: unknown parameter"),
    ({"vehicle.spring_front_npm+vehicle.damper_front_nspm": [[16000, 1000]], "vehicle.spring_front_npm": 1.0},
     "vehicle.spring_front_npm: given alone and in the zipped"),
    ({"lqr.force_ref_n": [500.0, -1.0], "controller": "lqr"}, "lqr.force_ref_n = -1.0: must be > 0"),
    ({"lqr.force_ref_n": [500.0, 1000.0], "controller": "passive"},
     "study: lqr.force_ref_n = 500.0: no scenario's controller is lqr (controllers passive); lqr.* applies to lqr"
     " rows"),
    ({"backstepping.c1": 5.0, "controller": ["passive", "lqr"]},
     "no scenario's controller is backstepping (controllers lqr, passive)"),
])
def test_bad_study_is_one_clear_error(params, needle):
    with pytest.raises(ParameterError) as err:
        parse_study({"parameters": {"road.height_m": 0.02, **params}})
    assert needle in str(err.value), str(err.value)


def _cli_refuses(argv: list[str], out: Path, needle: str) -> None:
    r = subprocess.run([sys.executable, "-m", "suspension.cli", *argv], capture_output=True, text=True,
                       cwd=out.parent)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and lines[0].startswith("suspension: error:"), r.stderr
    assert needle in lines[0], lines[0]
    assert not out.exists()


def test_bad_design_file_in_a_study_is_refused_before_any_work(tmp_path):
    (tmp_path / "broken.json").write_text("{not json")
    study = tmp_path / "s.toml"
    study.write_text('[parameters]\ncontroller = "fuzzy-hinf"\ndesign = "broken.json"\n"road.height_m" = 0.02\n')
    _cli_refuses(["sweep", str(study), "--out", str(tmp_path / "o")], tmp_path / "o",
                 "study: design = 'broken.json': ")
    study.write_text('[parameters]\ncontroller = "fuzzy-hinf"\npreset = "sporty"\n"road.height_m" = 0.02\n')
    _cli_refuses(["sweep", str(study), "--out", str(tmp_path / "o")], tmp_path / "o", "preset = 'sporty'")
    study.write_text('[parameters]\n"lqr.nope" = 1\n"road.height_m" = 0.02\n')
    _cli_refuses(["sweep", str(study), "--out", str(tmp_path / "o")], tmp_path / "o", "lqr.nope: unknown parameter")
    (tmp_path / "bad.toml").write_text("[lqr]\nforce_ref_n = -1\n")
    study.write_text('[parameters]\n"road.height_m" = 0.02\n')
    _cli_refuses(["sweep", str(study), "--config", "bad.toml", "--out", str(tmp_path / "o")], tmp_path / "o",
                 "config file 'bad.toml': lqr.force_ref_n = -1")


@pytest.mark.parametrize("controllers,needle", [
    ("passive,fuzzy-hinf@paper,fuzzy-hinf@paper", "fuzzy-hinf@paper is given twice"),
    ("a=passive,a=lqr", "--controllers = 'a=passive,a=lqr': a is given twice"),
    ("fuzzy-hinf@sporty", "@sporty is neither a design preset (balanced, clearance, paper, physical) nor an"
                          " existing design file"),
    ("lqr@paper", "lqr takes no LMI design"),
    ("=lqr", "an empty label"),
    ("fuzzy-hinf@", "nothing after '@'"),
    ("x=fuzzy-hinf@broken.json", "broken.json"),
    ("passive,pass=lqr,passive", "passive is given twice; passive has no design to choose, so a second one would"
                                 " be the same run: list it once"),
    ("a b=lqr", "label 'a b' may hold letters, digits and _ . + - only"),
])
def test_bad_compare_list_is_one_clear_error(tmp_path, controllers, needle):
    (tmp_path / "broken.json").write_text("{not json")
    _cli_refuses(["compare", "--controllers", controllers, "--road", "mild", "--out", str(tmp_path / "o")],
                 tmp_path / "o", needle)


def test_the_scenario_record_is_frozen_and_checked():
    sc = make_scenario(Config(), controller="lqr", road="mild", duration_s=1.0)
    with pytest.raises(AttributeError):
        sc.dt_s = 0.002  # type: ignore[misc]
    with pytest.raises(ParameterError, match="dt_s = 0.01"):
        make_scenario(Config(), road="mild", dt_s=0.01)
    with pytest.raises(ParameterError, match="inner = 'hydraulic': unknown"):
        make_scenario(Config(), road="mild", inner="hydraulic")
    with pytest.raises(ParameterError, match="seed = 3: applies to a random road"):
        make_scenario(Config(), road="mild", seed=3)
    assert math.isclose(sc.duration_s / sc.dt_s, sc.n_steps)


@pytest.mark.parametrize("argv,needle", [
    (["--road", "mild", "--speed", "-5"], "--speed = -5.0: must be a finite number > 0"),
    (["--road", "iso8608:C", "--seed", "-1"], "--seed = -1: must be a whole number >= 0"),
    (["--road", "mild", "--duration", "1e9"], "--duration = 1000000000.0 s at --dt = 0.001 s: 1e+12 steps, above the"
                                              " limit of 1e+08; shorten --duration or raise --dt"),
])
def test_a_run_option_is_refused_under_its_own_flag(tmp_path, argv, needle):
    _cli_refuses(["simulate", *argv, "--out", str(tmp_path / "o")], tmp_path / "o", needle)
