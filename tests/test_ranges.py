"""Issue 20.9: every parameter has a plausible range for a road vehicle and its actuator
(``PLAUSIBLE`` in :mod:`suspension.model.params`, shown by ``config show`` and in
docs/assumptions.md); a value outside it is refused naming the field, the value and the range,
unless ``[research] allow_implausible = true`` (``allow_implausible=True`` in Python) lets it through.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest

from suspension import cli
from suspension.exceptions import ParameterError
from suspension.model.fuzzy import Membership, check_membership_for
from suspension.model.params import (
    PLAUSIBLE,
    ActuatorParams,
    ArcParams,
    BacksteppingParams,
    Config,
    LqrParams,
    VehicleParams,
    load_config,
)
from suspension.model.road import parse_road
from suspension.studies.study import parse_study, split_config

ROOT = Path(__file__).resolve().parents[1]
RECORDS = {"vehicle": VehicleParams, "actuator": ActuatorParams, "arc": ArcParams, "lqr": LqrParams,
           "backstepping": BacksteppingParams}
NUMBER_FIELDS = [f"{sec}.{f.name}" for sec, rec in RECORDS.items() for f in dataclasses.fields(rec)
                 if f.metadata.get("kind", float) is float]


def _cli(capsys, *argv):
    try:
        rc = cli.main(list(argv))
    except SystemExit as exc:
        rc = exc.code
    cap = capsys.readouterr()
    return rc, cap.out, [line for line in cap.err.splitlines() if line.strip()]


def test_every_number_of_every_table_has_a_range_and_its_default_is_inside():
    assert sorted(k for k in PLAUSIBLE if not k.startswith("road.")) == sorted(NUMBER_FIELDS)
    for name in NUMBER_FIELDS:
        sec, field = name.split(".")
        lo, hi, why = PLAUSIBLE[name]
        default = next(f.default for f in dataclasses.fields(RECORDS[sec]) if f.name == field)
        assert lo <= default <= hi and lo < hi and why, name


def _outside(name: str) -> float:
    """A value beyond the plausible range that the field's hard limits allow (above it, or below it
    where the hard upper limit is the range's own, as pressure_margin <= 1)."""
    sec, field = name.split(".")
    lo, hi, _ = PLAUSIBLE[name]
    hard_hi = next(f.metadata.get("hi") for f in dataclasses.fields(RECORDS[sec]) if f.name == field)
    return lo / 2 if hard_hi is not None and hard_hi <= hi else hi * 10  # every range here has hi > 0


@pytest.mark.parametrize("name", NUMBER_FIELDS)
def test_a_value_outside_its_range_is_refused_naming_field_value_and_range(name):
    sec, field = name.split(".")
    lo, hi, _ = PLAUSIBLE[name]
    value = _outside(name)
    with pytest.raises(ParameterError) as exc:
        RECORDS[sec](**{field: value})
    msg = str(exc.value)
    assert msg.startswith(f"{name} = {value!r}: outside the plausible range {lo:g} to {hi:g}"), msg
    assert "[research] allow_implausible = true" in msg
    # the research switch lets it through (unless a rule between fields refuses it, not the range)
    try:
        RECORDS[sec](**{field: value}, allow_implausible=True)
    except ParameterError as other:
        assert "plausible" not in str(other), other


@pytest.mark.parametrize("name", NUMBER_FIELDS)
def test_both_ends_of_a_range_are_accepted(name):
    sec, field = name.split(".")
    lo, hi, _ = PLAUSIBLE[name]
    for value in (lo, hi):
        try:
            assert getattr(RECORDS[sec](**{field: value}), field) == value
        except ParameterError as other:  # a hard limit (> 0) or a rule between fields, never the range
            assert "plausible" not in str(other), other


# the issue's examples, each from a config file on the command line: one line, exit 2, nothing written
EXAMPLES = [
    ("vehicle", "sprung_mass_kg", "1e30", "100 to 10000 kg"),
    ("vehicle", "rattle_limit_m", "1e-9", "0.01 to 0.5 m"),
    ("vehicle", "a_m", "2e-6", "0.2 to 5 m"),  # a 2 um wheelbase
    ("vehicle", "c_m", "1e-9", "0.2 to 1.5 m"),  # a 1 nm track
    ("vehicle", "gravity_mps2", "1e-300", "9.7 to 9.9 m/s^2"),
    ("vehicle", "unsprung_front_kg", "1e6", "10 to 300 kg"),
    ("actuator", "supply_pressure_pa", "1e-3", "1e+06 to 5e+07 Pa"),  # a 1 mPa supply
    ("arc", "c1", "1e9", "1 to 10000 1/s"),
    ("lqr", "deflection_ref_m", "1e-9", "0.0001 to 1 m"),
    ("backstepping", "c2", "1e6", "0.1 to 1000 1/s"),
]


@pytest.mark.parametrize("table,field,value,rng", EXAMPLES)
def test_the_issues_absurd_values_are_refused_from_the_cli(tmp_path, capsys, table, field, value, rng):
    cfg = tmp_path / "c.toml"
    cfg.write_text(f"[{table}]\n{field} = {value}\n")
    out = tmp_path / "out"
    rc, _, err = _cli(capsys, "simulate", "--config", str(cfg), "--road", "mild", "--duration", "0.1", "--out",
                      str(out))
    assert rc == 2 and len(err) == 1 and not out.exists(), err
    assert f"{table}.{field} = " in err[0] and f"outside the plausible range {rng}" in err[0], err[0]
    # deliberately, for research: the range no longer refuses it
    cfg.write_text(f"[research]\nallow_implausible = true\n[{table}]\n{field} = {value}\n")
    assert getattr(getattr(load_config(cfg), table), field) == float(value)


def test_real_cars_and_light_trucks_are_inside():
    cars = [Config(), load_config(ROOT / "examples" / "heavy-car.toml"), load_config(ROOT / "examples" / "knobs.toml")]
    truck = VehicleParams(sprung_mass_kg=3000.0, pitch_inertia_kgm2=9000.0, roll_inertia_kgm2=2500.0, a_m=1.6,
                          b_m=2.0, c_m=0.85, d_m=0.85, spring_front_npm=90000.0, spring_rear_npm=150000.0,
                          damper_front_nspm=6000.0, damper_rear_nspm=8000.0, unsprung_front_kg=120.0,
                          unsprung_rear_kg=180.0, tyre_front_npm=600000.0, tyre_rear_npm=800000.0,
                          rattle_limit_m=0.12)
    small = VehicleParams(sprung_mass_kg=800.0, pitch_inertia_kgm2=900.0, roll_inertia_kgm2=300.0, a_m=1.0, b_m=1.3,
                          c_m=0.65, d_m=0.65, spring_front_npm=15000.0, spring_rear_npm=15000.0,
                          unsprung_front_kg=25.0, unsprung_rear_kg=25.0, rattle_limit_m=0.05)
    assert all(isinstance(c, Config) for c in cars) and truck.sprung_mass_kg == 3000.0 and small.rattle_limit_m == 0.05


def test_config_show_shows_each_range_and_the_research_switch(capsys):
    rc, out, _ = _cli(capsys, "config", "show")
    assert rc == 0
    for name in NUMBER_FIELDS:
        sec, field = name.split(".")
        lo, hi, _ = PLAUSIBLE[name]
        line = next(x for x in out.splitlines() if x.startswith(f"{field} = ") and x in _table(out, sec))
        assert line.endswith(f"; plausible {lo:g} to {hi:g}"), line
    assert "[research]" in out and "allow_implausible = false" in _table(out, "research")


def _table(text: str, name: str) -> str:
    return text.split(f"\n[{name}]\n", 1)[1].split("\n[", 1)[0]


def test_the_docs_list_every_range_as_the_code_has_it():
    doc = (ROOT / "docs" / "assumptions.md").read_text(encoding="utf-8")
    rows = dict(re.findall(r"^\| `([a-z0-9_.]+)` \| ([^|]+?) \|", doc, re.M))
    for name, (lo, hi, _) in PLAUSIBLE.items():
        assert rows.get(name) == f"{lo:g} to {hi:g}", name
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert "[research]" in readme and "allow_implausible = true" in readme


# ------------------------------------------------------------------------------ roads, studies, designs
@pytest.mark.parametrize("spec,needle", [
    ("iso8608:C,ramp_m=1e9", "road.ramp_m = 1000000000.0: outside the plausible range 0 to 10000 m"),
    ("iso8608:C,length_m=100,ramp_m=500", "road.ramp_m = 500.0: longer than the road (length_m = 100 m)"),
    ("bump:height_m=5", "road.height_m = 5.0: outside the plausible range -0.5 to 0.5 m"),
    ("step:height_m=-3", "road.height_m = -3.0: outside the plausible range"),
    ("sine:amplitude_m=2", "road.amplitude_m = 2.0: outside the plausible range"),
    ("mild:speed_mps=1000", "road.speed_mps = 1000.0: outside the plausible range 0.1 to 100 m/s"),
    ("iso8608:C,length_m=1e9", "road.length_m = 1000000000.0: outside the plausible range"),
])
def test_absurd_road_numbers_are_refused(spec, needle):
    with pytest.raises(ParameterError) as exc:
        parse_road(spec, duration_s=2.0)
    assert needle in str(exc.value)


def test_a_ramp_longer_than_the_road_sized_to_the_run_is_refused_even_for_research():
    with pytest.raises(ParameterError, match=r"ramp_m = 1000000000.0: longer than the road this run covers \(30 m"):
        parse_road("iso8608:C,ramp_m=1e9", duration_s=2.0, allow_implausible=True)
    assert parse_road("bump:height_m=5", allow_implausible=True).height_m == 5.0
    # the default 20 m fade-in is no reason to refuse a short run: the road is made at least that long
    assert parse_road("iso8608:C", duration_s=0.5).length_m == 20.0


def test_the_cli_road_takes_the_configs_research_switch(tmp_path, capsys):
    rc, _, err = _cli(capsys, "simulate", "--road", "bump:height_m=0.8", "--duration", "0.1", "--out",
                      str(tmp_path / "a"))
    assert rc == 2 and "outside the plausible range" in err[0]
    cfg = tmp_path / "r.toml"
    cfg.write_text("[research]\nallow_implausible = true\n")
    rc, _, err = _cli(capsys, "simulate", "--config", str(cfg), "--road", "bump:height_m=0.8", "--duration", "0.1",
                      "--out", str(tmp_path / "b"))
    assert "plausible" not in " ".join(err)  # it ran (or failed for another reason)


def test_decimate_above_the_runs_steps_is_refused(tmp_path, capsys):
    rc, _, err = _cli(capsys, "simulate", "--road", "mild", "--duration", "0.1", "--decimate", "101", "--out",
                      str(tmp_path / "o"))
    assert rc == 2 and len(err) == 1 and not (tmp_path / "o").exists()
    assert "--decimate = 101: above the run's 100 steps" in err[0] and "must be <= 100" in err[0]


def test_membership_breakpoints_beyond_the_rattle_limit_are_refused(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[design.membership]\nlow_m = 0.05\nhigh_m = 0.1\n")  # the default rattle limit is 0.08 m
    rc, _, err = _cli(capsys, "design", "--config", str(cfg), "--out", str(tmp_path / "d.json"))
    assert rc == 2 and len(err) == 1 and not (tmp_path / "d.json").exists()
    assert "design.membership.high_m = 0.1 m: beyond the rattle limit vehicle.rattle_limit_m = 0.08 m" in err[0]
    # the paper's absolute breakpoints (0.02-0.06 m) on a car with 50 mm of stroke
    small = VehicleParams(rattle_limit_m=0.05)
    with pytest.raises(ParameterError, match="high_m = 0.06 m: beyond the rattle limit"):
        check_membership_for(Membership(0.02, 0.06), small)
    from suspension.registry import design_spec

    with pytest.raises(ParameterError, match="high_m = 0.06 m: beyond the rattle limit"):
        design_spec("fuzzy-hinf", Config(vehicle=small), "paper")
    assert design_spec("fuzzy-hinf", Config(vehicle=small), "clearance").membership.high_m == pytest.approx(0.0375)
    assert design_spec("fuzzy-hinf", Config(vehicle=small)).membership.high_m == pytest.approx(0.05)  # balanced
    check_membership_for(Membership(0.02, 0.06), VehicleParams(rattle_limit_m=0.05, allow_implausible=True))


def test_a_study_refuses_an_absurd_value_unless_it_says_research():
    src = {"study": {"duration_s": 0.05}, "parameters": {"vehicle.sprung_mass_kg": [1300.0, 1e5],
                                                         "road.height_m": 0.02}}
    with pytest.raises(ParameterError, match=r"scenario 1: vehicle.sprung_mass_kg = 100000.0: outside the plausible"):
        parse_study(src)
    study = parse_study({**src, "research": {"allow_implausible": True}})
    assert all(s["research.allow_implausible"] is True for s in study.scenarios)  # every row says so
    cfg, _ = split_config(study.scenarios[1])
    assert cfg.vehicle.sprung_mass_kg == 1e5 and cfg.research.allow_implausible


def test_a_sweep_of_research_values_runs_and_records_the_switch(tmp_path):
    import csv

    from suspension.studies.sweep import run_study

    study = parse_study({"study": {"duration_s": 0.05}, "research": {"allow_implausible": True},
                         "parameters": {"vehicle.sprung_mass_kg": [1300.0, 12000.0], "road.height_m": 0.02}})
    path = run_study(study, tmp_path / "run", executor="serial", progress=False)
    rows = list(csv.DictReader(path.read_text().splitlines()))
    assert [r["in.vehicle.sprung_mass_kg"] for r in rows] == ["1300.0", "12000.0"]
    assert {r["in.research.allow_implausible"] for r in rows} == {"True"} and {r["status"] for r in rows} == {"ok"}
