"""``suspension assess`` and :mod:`suspension.studies.assess`: the CLI writes its four files, bad
inputs are refused before any work with nothing written, passive's ratios are 1, a target's verdict
follows the data (on rows built by hand), and an assess row is the run ``compare`` makes of the
same condition."""

from __future__ import annotations

import csv
import json
import math

import pytest

from suspension.cli import main
from suspension.model.params import Config
from suspension.model.road import parse_road
from suspension.studies.assess import (
    CONDITION_COLUMNS,
    DEFAULT_INNER,
    OUTPUTS,
    RATIO_METRICS,
    SCORECARD_METRICS,
    TARGETS,
    Condition,
    assess,
    battery,
    evaluate_targets,
    ratio,
    scorecard_metrics,
)
from suspension.studies.compare import compare


def _code(argv):
    """main's exit code; argparse's own refusals (a bad choice) exit through SystemExit."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


def _rows(path):
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("assess") / "quick"
    argv = ["--quiet", "assess", "--controllers", "fuzzy-hinf", "--quick", "--out", str(out)]
    assert main(argv) == 0
    return out


# ------------------------------------------------------------------------------------- the CLI's files
def test_cli_writes_the_four_files(quick_run):
    assert sorted(p.name for p in quick_run.iterdir() if not p.name.startswith(".")) == sorted(OUTPUTS)
    rows = _rows(quick_run / "scorecard.csv")
    conds = battery(quick=True)
    # passive is run although not listed, first in each condition
    assert [r["controller"] for r in rows] == ["passive", "fuzzy-hinf"] * len(conds)
    assert [r["condition"] for r in rows[::2]] == [c.label for c in conds]
    cols = list(rows[0])
    assert cols[:len(CONDITION_COLUMNS) + 1] == [*CONDITION_COLUMNS, "controller"]
    assert set(SCORECARD_METRICS) | {f"{k}_ratio_to_passive" for k in RATIO_METRICS} <= set(cols)
    for r in rows:
        for k in SCORECARD_METRICS:
            assert math.isfinite(float(r[k]))
    prov = json.loads((quick_run / "assess.json").read_text())
    assert prov["inner"] == "arc" and prov["dt_s"] == 1e-3 and prov["suspension_version"]
    assert prov["config"]["vehicle"]["sprung_mass_kg"] == Config().vehicle.sprung_mass_kg
    assert prov["design_by_controller"]["fuzzy-hinf"]["sha256"] == prov["design_sha256"]
    assert len(prov["battery"]["conditions"]) == len(conds) and prov["battery"]["quick"] is True
    assert sorted(prov["verdicts"]["fuzzy-hinf"]) == sorted(TARGETS)
    md = (quick_run / "scorecard.md").read_text()
    assert "## Targets" in md and all(f"| {t} |" in md for t in TARGETS)
    assert (quick_run / "scorecard.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_passive_ratio_is_one_and_others_are_the_quotient(quick_run):
    rows = _rows(quick_run / "scorecard.csv")
    for p, c in zip(rows[::2], rows[1::2], strict=True):
        assert p["controller"] == "passive"
        for k in RATIO_METRICS:
            assert float(p[f"{k}_ratio_to_passive"]) == 1.0
            if float(p[k]) != 0:
                assert float(c[f"{k}_ratio_to_passive"]) == pytest.approx(float(c[k]) / float(p[k]), rel=1e-9)
            elif float(c[k]) != 0:
                assert c[f"{k}_ratio_to_passive"] == ""  # no ratio to a zero


def test_cli_default_inner_is_the_librarys():
    from suspension.cli import build_parser

    args = build_parser().parse_args(["assess", "--controllers", "passive", "--out", "x"])
    assert args.inner == DEFAULT_INNER == "arc"


# ------------------------------------------------------------------------------------- bad inputs
@pytest.mark.parametrize("extra, message", [
    (["--controllers", "passive,nope"], "--controllers"),
    (["--controllers", "passive", "--inner", "hydraulic"], "--inner"),
    (["--controllers", "fuzzy-hinf", "--preset", "paper", "--design", "DESIGN"], "--preset"),
    (["--controllers", "passive", "--dt", "0.01"], "--dt"),
    (["--controllers", "passive", "--config", "MISSING.toml"], "MISSING.toml"),
])
def test_bad_input_is_refused_with_nothing_written(tmp_path, capsys, extra, message):
    design = tmp_path / "design.json"
    design.write_text("{}")
    extra = [str(design) if e == "DESIGN" else str(tmp_path / e) if e == "MISSING.toml" else e for e in extra]
    out = tmp_path / "out"
    assert _code(["assess", "--quick", *extra, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("suspension: error:") and err.count("\n") == 1 and message in err
    assert not out.exists()


def test_bad_out_is_refused(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert _code(["assess", "--quick", "--controllers", "passive", "--out", str(blocker / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("suspension: error:") and err.count("\n") == 1 and "--out" in err
    assert blocker.read_text() == "not a folder"


def test_library_refuses_a_condition_before_any_design_or_run():
    # a 0.1 m ramp at 60 m/s spans 1.7 road steps of 1 ms: the road check refuses it, naming the condition
    with pytest.raises(Exception, match="pothole 5 cm @ 60 m/s"):
        assess(Config(), "passive", conditions=[Condition("pothole", 60.0, 1.0, height_m=0.05)])


# ------------------------------------------------------------------------------------- the battery
def test_battery_covers_the_issue_and_random_roads_are_long_and_seeded():
    full = battery()
    iso = [c for c in full if c.kind == "iso8608"]
    assert {c.road_class for c in iso} == set("ABCDE") and {c.speed_mps for c in iso} == {10.0, 20.0, 30.0}
    assert all(c.seed is not None for c in iso) and len({c.seed for c in iso}) >= 3
    assert all(c.duration_s >= 10.0 and c.duration_s * c.speed_mps >= 1000.0 - 1e-9 for c in iso)
    bumps = [c for c in full if c.kind == "bump"]
    assert min(c.height_m for c in bumps) == 0.01 and max(c.height_m for c in bumps) == 0.15
    assert {c.speed_mps for c in bumps} == {5.0, 10.0, 20.0, 30.0}
    assert {c.kind for c in full} == {"iso8608", "bump", "pothole", "kerb"}
    assert len(battery(quick=True)) < 10
    assert len({c.label for c in full}) == len(full)


def test_condition_road_is_the_study_road():
    from suspension.studies.study import make_road

    for c in battery():
        study = make_road({k.removeprefix("road."): v for k, v in c.road_fields().items()})
        cli = parse_road(c.road, speed_mps=c.speed_mps, seed=c.seed or 0, duration_s=c.duration_s)
        assert study.describe() | {"length_m": None} == cli.describe() | {"length_m": None}, c.label


def test_ratio():
    assert ratio(1.0, 2.0) == 0.5 and ratio(0.0, 0.0) == 1.0 and ratio(3.0, 0.0) is None


# ------------------------------------------------------------------------------------- target verdicts
_GOOD = {"wk_rms_body_accel_max": 0.5, "rms_body_accel_max": 0.2, "peak_body_accel_max": 0.5,
         "dynamic_tyre_load_ratio_max": 0.9, "time_tyre_off_s_max": 0.0, "bumpstop_contacts_total": 0}
_PASSIVE = {"wk_rms_body_accel_max": 1.0, "rms_body_accel_max": 1.0, "peak_body_accel_max": 1.0,
            "dynamic_tyre_load_ratio_max": 1.0, "time_tyre_off_s_max": 0.0, "bumpstop_contacts_total": 0}


def _row(controller, kind, speed, metrics, road_class=None, height=None, seed=None):
    return {"controller": controller, "kind": kind, "road_class": road_class, "height_m": height,
            "speed_mps": speed, "seed": seed, **metrics}


def _battery_rows(change=None):
    """Passive and 'x' on one condition of every target's kind; ``change`` = (controller, group test, key, value)."""
    conds = [("iso8608", 20.0, "C", None), ("iso8608", 20.0, "E", None), ("bump", 10.0, None, 0.02),
             ("bump", 20.0, None, 0.09), ("pothole", 15.0, None, 0.05), ("kerb", 30.0, None, 0.08)]
    rows = []
    for kind, v, klass, h in conds:
        for seed in ((0, 1) if kind == "iso8608" else (None,)):
            for name, base in (("passive", _PASSIVE), ("x", _GOOD)):
                m = dict(base)
                if change and change[0] == name and change[1](kind, klass, h, v):
                    m[change[2]] = change[3]
                rows.append(_row(name, kind, v, m, klass, h, seed))
    return rows


def _verdicts(rows):
    return {v.target: v for v in evaluate_targets(rows)}


def test_every_target_holds_on_good_rows():
    v = _verdicts(_battery_rows())
    assert {t: x.status for t, x in v.items()} == {t: "held" for t in TARGETS}


_iso_c = lambda k, c, h, v: k == "iso8608" and c == "C"  # noqa: E731
_iso_e = lambda k, c, h, v: k == "iso8608" and c == "E"  # noqa: E731
_small = lambda k, c, h, v: k == "bump" and h == 0.02  # noqa: E731
_big = lambda k, c, h, v: k == "bump" and h == 0.09  # noqa: E731
_kerb = lambda k, c, h, v: k == "kerb"  # noqa: E731


@pytest.mark.parametrize("target, change, worst, value", [
    ("T1", ("x", _iso_c, "wk_rms_body_accel_max", 0.81), "ISO C @ 20 m/s", 0.81),
    ("T2", ("x", _iso_c, "dynamic_tyre_load_ratio_max", 1.01), "ISO C @ 20 m/s", 1.01),
    ("T3", ("x", _iso_c, "bumpstop_contacts_total", 1), "ISO C @ 20 m/s", 1.0),
    ("T4", ("x", _iso_e, "wk_rms_body_accel_max", 1.2), "ISO E @ 20 m/s", 1.2),
    ("T4", ("x", _iso_e, "bumpstop_contacts_total", 2), "ISO E @ 20 m/s", 2.0),
    ("T5", ("x", _small, "rms_body_accel_max", 0.31), "bump 2 cm @ 10 m/s", 0.31),
    ("T6", ("x", _big, "peak_body_accel_max", 1.5), "bump 9 cm @ 20 m/s", 1.5),
    ("T6", ("x", _kerb, "rms_body_accel_max", 1.1), "kerb 8 cm @ 30 m/s", 1.1),
    ("T7", ("x", _big, "time_tyre_off_s_max", 0.01), "bump 9 cm @ 20 m/s", 0.01),
    ("T8", ("x", _big, "bumpstop_contacts_total", 1), "bump 9 cm @ 20 m/s", 1.0),
])
def test_a_verdict_flips_when_the_data_do(target, change, worst, value):
    v = _verdicts(_battery_rows(change))
    assert v[target].status == "failed" and v[target].worst == worst
    assert v[target].value == pytest.approx(value) and v[target].failures == 1
    assert all(x.status == "held" for t, x in v.items() if t != target)


def test_verdict_reads_passive_of_the_same_condition_and_seed_means():
    # T3 only where passive has no contact; T8 not above 20 m/s; T1 on the mean over the seeds
    rows = _battery_rows(("passive", _iso_c, "bumpstop_contacts_total", 3))
    for r in rows:
        if r["controller"] == "x" and r["road_class"] == "C":
            r["bumpstop_contacts_total"] = 2  # fewer than passive's: T3 does not judge it, T1-T2 still hold
    v = _verdicts(rows)
    assert v["T3"].status == "not evaluated" and v["T1"].status == "held"
    rows = _battery_rows(("x", _kerb, "bumpstop_contacts_total", 1))  # the kerb is at 30 m/s
    assert _verdicts(rows)["T8"].status == "held"
    rows = _battery_rows()
    seed0 = next(r for r in rows if r["controller"] == "x" and r.get("road_class") == "C" and r["seed"] == 0)
    seed0["wk_rms_body_accel_max"] = 1.0  # mean over seeds (1.0 + 0.5) / 2 = 0.75 <= 0.8
    assert _verdicts(rows)["T1"].status == "held"
    seed0["wk_rms_body_accel_max"] = 1.2  # mean 0.85
    assert _verdicts(rows)["T1"].status == "failed" and _verdicts(rows)["T1"].value == pytest.approx(0.85)


def test_targets_without_conditions_are_not_evaluated_and_missing_passive_is_refused():
    rows = [r for r in _battery_rows() if r["kind"] == "bump"]
    v = _verdicts(rows)
    assert v["T1"].status == "not evaluated" and v["T5"].status == "held"
    with pytest.raises(Exception, match="no passive row"):
        evaluate_targets([r for r in rows if not (r["controller"] == "passive" and r["height_m"] == 0.09)])


# ------------------------------------------------------------------------------------- assess = compare
@pytest.mark.parametrize("cond", [Condition("bump", 20.0, 2.0, height_m=0.09),
                                  Condition("iso8608", 20.0, 2.0, road_class="D", seed=2),
                                  Condition("pothole", 15.0, 2.0, height_m=0.05)], ids=lambda c: c.label)
def test_assess_row_equals_compare_of_the_same_condition(cond):
    cfg = Config()
    names = ["passive", "fuzzy-hinf", "lqr"]
    a = assess(cfg, names, "arc", conditions=[cond])
    road = parse_road(cond.road, speed_mps=cond.speed_mps, seed=cond.seed or 0, duration_s=cond.duration_s)
    from suspension.design import DesignCache

    cmp = compare(cfg, names, road, "arc", duration_s=cond.duration_s, cache=DesignCache.from_environment())
    for row, full, ref in zip(a.rows, a.metrics, cmp.table, strict=True):
        assert row["controller"] == ref["controller"]
        expected = scorecard_metrics(ref, cond.duration_s)
        for k, v in expected.items():
            assert row[k] == pytest.approx(v, rel=1e-9, abs=1e-9), (row["controller"], k)
        for k, v in full.items():  # every metric of the batched row, not only the scorecard's
            if isinstance(v, float):
                assert v == pytest.approx(ref[k], rel=1e-9, abs=1e-9), (row["controller"], k)
    assert a.rows[1]["wk_rms_body_accel_max"] != a.rows[0]["wk_rms_body_accel_max"]  # not one run copied


def test_random_road_rows_reproduce_the_design_models_ratios():
    """The battery's ISO rows (three seeds, 1 km each) give the default design's RMS ratios to passive
    that the frequency-domain design model (design.h2, exact PSD integrals, no simulation) predicts:
    within 1 % at 20 m/s on class A (linear there). On 200 m records the mean of the same three
    seeds read 1.029 for the tyre load against the model's 0.997, the reason for the 1 km."""
    import numpy as np

    from suspension.design import DesignCache
    from suspension.design.h2 import GROUPS, N_PLANT, road_spectrum_model
    from suspension.scenario import ControllerChoice, design_of

    cfg = Config()
    iso = [c for c in battery() if c.kind == "iso8608" and c.road_class == "A" and c.speed_mps == 20.0]
    a = assess(cfg, ["fuzzy-hinf"], "arc", conditions=iso)
    mean = {name: {k: float(np.mean([r[k] for r in a.rows if r["controller"] == name]))
                   for k in ("wk_rms_body_accel_max", "dynamic_tyre_load_ratio_max")}
            for name in ("passive", "fuzzy-hinf")}
    design = design_of(ControllerChoice("fuzzy-hinf"), cfg, cache=DesignCache.from_environment())
    model = road_spectrum_model(cfg.vehicle, cfg.actuator.force_limit_n, speeds_mps=(20.0,), points=400)
    comfort = design.gains[0][:, :N_PLANT]  # rule 1, every corner comfortable: class A stays in it
    v_on, v_off = model.variances(comfort)[0], model.variances(np.zeros((4, N_PLANT)))[0]
    for group, metric in (("wk", "wk_rms_body_accel_max"), ("tyre", "dynamic_tyre_load_ratio_max")):
        g = GROUPS.index(group)
        predicted = np.sqrt(v_on[g].max() / v_off[g].max())
        measured = mean["fuzzy-hinf"][metric] / mean["passive"][metric]
        assert measured == pytest.approx(predicted, rel=0.01), (group, measured, predicted)


@pytest.mark.slow
def test_full_battery_through_the_cli(tmp_path):
    out = tmp_path / "full"
    assert main(["--quiet", "assess", "--controllers", "passive,fuzzy-hinf", "--out", str(out)]) == 0
    rows = _rows(out / "scorecard.csv")
    assert len(rows) == 2 * len(battery())
    verdicts = json.loads((out / "assess.json").read_text())["verdicts"]["fuzzy-hinf"]
    assert all(v["status"] in ("held", "failed") for v in verdicts.values())


def test_cli_row_equals_the_compare_command_it_names(quick_run, tmp_path):
    """The way scorecard.md tells a user to rerun a condition: ``compare --road ROAD --speed V
    --duration D`` through the same inner loop gives the same numbers."""
    rows = [r for r in _rows(quick_run / "scorecard.csv") if r["kind"] == "pothole"]
    out = tmp_path / "cmp"
    r = rows[0]
    assert main(["--quiet", "compare", "--controllers", "passive,fuzzy-hinf", "--inner", "arc", "--road", r["road"],
                 "--speed", r["speed_mps"], "--duration", r["duration_s"], "--out", str(out)]) == 0
    ref = {x["controller"]: x for x in _rows(out / "metrics.csv")}
    assert [x["controller"] for x in rows] == ["passive", "fuzzy-hinf"]
    for row in rows:
        expected = scorecard_metrics({k: float(v) for k, v in ref[row["controller"]].items() if k != "controller"},
                                     float(row["duration_s"]))
        for k, v in expected.items():
            assert float(row[k]) == pytest.approx(v, rel=1e-9, abs=1e-9), (row["controller"], k)


def test_a_diverged_run_is_an_error_not_a_row(monkeypatch, tmp_path, capsys):
    import suspension.studies.sweep as sweep

    real = sweep.run_chunk

    def diverge(task):
        rows = real(task)
        rows[-1] = {**rows[-1], "status": "diverged at t = 0.5 s: non-finite state"}
        return rows

    monkeypatch.setattr(sweep, "run_chunk", diverge)
    cond = Condition("bump", 10.0, 1.0, height_m=0.03)
    with pytest.raises(Exception, match="lqr on bump 3 cm @ 10 m/s: diverged at t = 0.5 s"):
        assess(Config(), "lqr", "ideal", conditions=[cond])
    out = tmp_path / "out"
    assert _code(["assess", "--quick", "--controllers", "lqr", "--inner", "ideal", "--out", str(out)]) == 1
    assert "diverged" in capsys.readouterr().err and not out.exists()


def test_scorecard_ticks_name_each_condition_with_its_units():
    """scorecard.png's condition labels say kind, size and speed with units (not 'ph 5cm 15')."""
    from suspension.analysis.plots import pyplot
    from suspension.studies.assess import _scorecard_figure

    conds = [Condition("pothole", 15.0, 0.5, height_m=0.05), Condition("kerb", 5.0, 0.5, height_m=0.08),
             Condition("iso8608", 20.0, 0.5, road_class="B", seed=0)]
    plt = pyplot()
    fig = _scorecard_figure(plt, assess(Config(), "lqr", "ideal", conditions=conds), None)
    ticks = [t.get_text() for t in fig.axes[-1].get_xticklabels()]
    plt.close(fig)
    assert sorted(ticks) == ["ISO B, 20 m/s", "kerb 8 cm, 5 m/s", "pothole 5 cm, 15 m/s"]
