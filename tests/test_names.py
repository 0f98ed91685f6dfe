"""One set of metric names with units (issue 21, item 2), checked from the outputs: the metric names of
``compare``, ``sweep`` and ``assess`` are names of ``simulate``'s ``metrics.json`` (or named from them by a
rule of :mod:`suspension.simulation.names`), with the same values for the same run, and every output
carries their units. ``reproduce``'s metrics.csv is checked the same way in tests/test_reproduce.py."""

from __future__ import annotations

import csv
import json
import math

import pytest

from suspension.cli import main
from suspension.model.params import CORNERS, Config
from suspension.simulation import names
from suspension.simulation.results import SIGNAL_UNITS

DURATION = "0.25"


def _simulate(tmp_path, controller: str, inner: str, road: str = "mild", *extra: str) -> dict:
    out = tmp_path / f"sim-{controller}-{inner}"
    assert main(["-q", "simulate", "--controller", controller, "--inner", inner, "--road", road,
                 "--duration", DURATION, *extra, "--out", str(out)]) == 0
    return json.loads((out / "metrics.json").read_text())


def _number(text: str) -> float | None:
    return None if text == "" else float(text)


def _rule_value(name: str, m: dict, passive: dict | None = None, duration_s: float | None = None) -> float:
    """A derived quantity's value computed here from metrics.json by the rule its name states (written
    out again, not read from the code under test)."""
    if name in m:
        return m[name]
    if name.endswith("_ratio_to_passive"):
        base = name[: -len("_ratio_to_passive")]
        a, b = _rule_value(base, m, None, duration_s), _rule_value(base, passive, None, duration_s)
        return 1.0 if a == b == 0 else a / b
    if name.endswith("_over_rattle_limit"):
        return _rule_value(name[: -len("_over_rattle_limit")], m, passive, duration_s) / m["rattle_limit_m"]
    if name.endswith("_per_s"):
        return _rule_value(name[: -len("_per_s")], m, passive, duration_s) / duration_s
    if name.endswith("_max"):
        return max(_rule_value(f"{name[:-4]}_{c}", m, passive, duration_s) for c in CORNERS)
    raise AssertionError(f"{name}: neither a metric of metrics.json nor named by a rule")


@pytest.mark.parametrize("inner", ["ideal", "arc", "backstepping"])
def test_metrics_json_has_a_unit_for_every_metric_from_the_one_table(tmp_path, inner):
    data = _simulate(tmp_path, "lqr", inner)
    m, units = data["metrics"], data["units"]
    assert list(units) == list(m)  # a unit for every metric, none for anything else
    assert list(m) == names.inner_metric_names(inner)  # the table lists exactly this run's metrics, in order
    for k in m:
        assert units[k] == names.unit(k) and names.describe(k)
        for prefix in ("rms_", "peak_"):  # a signal's RMS and peak are in the signal's own unit
            sig = k[len(prefix):].rsplit("_", 1)[0] if k[len(prefix):].rsplit("_", 1)[-1] in CORNERS \
                else k[len(prefix):]
            if k.startswith(prefix) and sig in SIGNAL_UNITS:
                assert units[k] == SIGNAL_UNITS[sig], k
    assert units["bumpstop_contacts_total"] == "count" and units["peak_deflection_ratio_FR"] == "-"
    assert units["vdv_body_accel_RL"] == "m/s^1.75" and units["time_tyre_off_s_FL"] == "s"
    assert units["actuator_energy_j_total"] == "J" and units["rattle_limit_m"] == "m"
    # the time series' columns keep their own units, under timeseries
    assert data["timeseries"]["units"]["body_accel_FR"] == "m/s^2"
    # the quantities the issue found missing from the sweep are metrics here
    for k in ("peak_dynamic_tyre_load_ratio_FR", "time_tyre_off_s_FR", "rms_force_desired_FR",
              "peak_bumpstop_force_FR", "rms_wheel_accel_FR"):
        assert k in m
    if inner == "arc":
        assert {"rms_theta_hat_FR", "peak_spool_RL"} <= set(m)


def test_a_name_that_no_rule_derives_is_refused():
    for bad in ("rms_accel_FR", "force_rms_FR", "dynamic_tyre_load_FR", "peak_deflection_ratio_FR_max"):
        with pytest.raises(Exception, match="not a metric of metrics.json nor derived"):
            names.unit(bad)
    assert names.unit("actuator_energy_j_total_per_s") == "W"
    assert names.base_metrics("peak_deflection_ratio_max") == [f"peak_deflection_ratio_{c}" for c in CORNERS]


def test_compare_uses_metrics_json_names_values_and_units(tmp_path):
    out = tmp_path / "cmp"
    assert main(["-q", "compare", "--controllers", "passive,lqr", "--inner", "arc", "--road", "mild", "--duration",
                 DURATION, "--out", str(out)]) == 0
    sim = _simulate(tmp_path, "lqr", "arc")
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    assert list(rows[0]) == ["controller", *sim["metrics"]]
    lqr = next(r for r in rows if r["controller"] == "lqr")
    assert {k: float(v) for k, v in lqr.items() if k != "controller"} == sim["metrics"]
    data = json.loads((out / "compare.json").read_text())
    assert data["units"] == sim["units"]
    md = (out / "metrics.md").read_text()
    for k, u in sim["units"].items():
        assert f"| {k} | {u} |" in md


def test_the_sweep_table_has_every_metric_of_metrics_json_with_its_value_and_unit(tmp_path):
    study = tmp_path / "study.toml"
    study.write_text('[study]\nname = "names"\nduration_s = ' + DURATION + '\n[parameters]\ncontroller = "lqr"\n'
                     'inner = ["ideal", "arc"]\n"road.kind" = "mild"\n')
    out = tmp_path / "sweep"
    assert main(["-q", "sweep", str(study), "--workers", "1", "--out", str(out)]) == 0
    rows = list(csv.DictReader((out / "results.csv").open()))
    import pyarrow.parquet as pq

    schema = pq.read_table(out / "results.parquet").schema
    table_units = json.loads(schema.metadata[b"suspension_units"])
    study_units = json.loads((out / "study.json").read_text())["units"]
    for inner in ("ideal", "arc"):
        sim = _simulate(tmp_path, "lqr", inner)
        row = next(r for r in rows if r["in.inner"] == inner)
        for k, v in sim["metrics"].items():  # every metric, under its name, with the value simulate gives
            assert k in row, k
            assert _number(row[k]) == pytest.approx(v, rel=1e-9, abs=1e-12), k
            assert schema.field(k).metadata[b"unit"].decode() == sim["units"][k] == table_units[k] == study_units[k]
        metric_cols = [k for k in row if not k.startswith("in.")
                       and k not in ("scenario", "engine", "status", "design_certified_for_plant")]
        for k in metric_cols:  # nothing else but a quantity named by a rule, and its value follows the rule
            if k not in sim["metrics"]:
                if row[k] == "":  # another inner loop's metric (theta_hat of ARC on the ideal row)
                    assert names.is_metric(k) and inner == "ideal"
                    continue
                assert _number(row[k]) == pytest.approx(_rule_value(k, sim["metrics"]), rel=1e-9), k
                assert table_units[k] == names.unit(k)


def test_assess_scorecard_names_are_metrics_or_rules_with_the_values_of_the_same_runs(tmp_path):
    from suspension.studies.assess import Condition, assess, write_assessment

    cond = Condition("bump", 10.0, float(DURATION), height_m=0.03)
    a = assess(Config(), "lqr", "ideal", conditions=[cond])
    write_assessment(a, tmp_path / "as")
    rows = list(csv.DictReader((tmp_path / "as" / "scorecard.csv").open()))
    units = json.loads((tmp_path / "as" / "assess.json").read_text())["units"]
    m = {c: _simulate(tmp_path, c, "ideal", cond.road, "--speed", "10")["metrics"] for c in ("passive", "lqr")}
    skip = {"condition", "kind", "road_class", "height_m", "speed_mps", "seed", "duration_s", "road", "controller"}
    for row in rows:
        cols = [k for k in row if k not in skip]
        assert set(cols) == set(units)
        for k in cols:
            assert units[k] == names.unit(k)  # refuses a name no rule derives
            if row[k] == "":
                continue
            want = _rule_value(k, m[row["controller"]], m["passive"], float(DURATION))
            assert float(row[k]) == pytest.approx(want, rel=1e-9, abs=1e-12), (row["controller"], k)
    assert not any(math.isnan(float(v)) for r in rows for k, v in r.items() if k not in skip and v)
