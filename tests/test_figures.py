"""Figures say what they show (issue 21, item 3): the data each figure draws, read back from its axes
and checked against numbers computed here from the results, its legends and titles naming the design,
the inner loop, the road and the speed, and every target of the scorecard drawn."""

import csv
import math
from pathlib import Path

import matplotlib.colors as mcolors
import matplotlib.figure
import numpy as np
import pytest

from shared import design_cache_dir
from suspension.analysis.plots import LAW_COLOURS, colour_of, plot_tracking
from suspension.cli import main
from suspension.model.params import Config


@pytest.fixture
def figures(monkeypatch):
    """Every figure saved while the test runs, by file name (the Figure itself, its axes readable)."""
    saved: dict[str, matplotlib.figure.Figure] = {}
    real = matplotlib.figure.Figure.savefig

    def record(self, fname, *args, **kwargs):
        name = Path(str(fname)).name
        saved[name.replace(".tmp.png", "").lstrip(".")] = self
        return real(self, fname, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", record)
    return saved


@pytest.fixture
def cache(tmp_path_factory, monkeypatch):
    path = design_cache_dir(tmp_path_factory)  # shared with the other modules' designs
    monkeypatch.setenv("SUSPENSION_CACHE", str(path))
    return path


def _csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _texts(fig):
    """Every text of a figure: titles, labels, annotations, legend entries."""
    out = [t.get_text() for t in fig.texts]
    if fig._suptitle is not None:
        out.append(fig._suptitle.get_text())
    for leg in fig.legends:
        out += [t.get_text() for t in leg.get_texts()]
    for ax in fig.axes:
        out += [ax.get_title(), ax.get_xlabel(), ax.get_ylabel(), *(t.get_text() for t in ax.texts)]
        if ax.get_legend() is not None:
            out += [t.get_text() for t in ax.get_legend().get_texts()]
    return out


def _hex(line):
    return mcolors.to_hex(line.get_color())


# ------------------------------------------------------------------ Figs. 3-4 and compare's panels
def test_compare_panels_name_design_and_inner_loop_and_mark_every_contact(tmp_path, figures, cache):
    from suspension.model.road import preset
    from suspension.simulation.metrics import metrics

    out = tmp_path / "cmp"
    assert main(["compare", "--controllers", "passive,lqr,fuzzy-hinf", "--road", "malevolent", "--duration", "1.2",
                 "--inner", "arc", "--out", str(out)]) == 0
    fig = figures["panels.png"]
    texts = _texts(fig)
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert legend == ["passive", "lqr (inner arc)", "fuzzy-hinf (design balanced, inner arc)"]
    assert "malevolent road at 10 m/s" in fig._suptitle.get_text() and "inner loop arc" in fig._suptitle.get_text()
    limit = Config().vehicle.rattle_limit_m
    assert f"rattle limit ±{limit:g} m" in texts and f"rattle limit {limit:+g} m" in texts
    # the contacts marked are the ones the metrics count: rerun passive here and count them independently
    from suspension.registry import make_controller, make_inner
    from suspension.simulation.engine import simulate

    res = simulate(Config().vehicle, preset("malevolent"), make_controller("passive", Config()),
                   make_inner("arc", Config()), duration_s=1.2, labels=["passive"])
    d = res["deflection"][:, 0, 0]
    over = np.abs(d) > limit
    starts = [i for i in range(len(d)) if over[i] and (i == 0 or not over[i - 1])]
    assert len(starts) == metrics(res)["bumpstop_contacts_FR"] > 0
    ax = next(a for a in fig.axes if a.get_title() == "(b) FR suspension deflection")
    marks = [ln for ln in ax.get_lines() if ln.get_marker() == "x" and _hex(ln) == colour_of("passive")]
    assert len(marks) == 1
    np.testing.assert_allclose(marks[0].get_xdata(), res.time_s[starts])
    assert f"passive: {len(starts)} FR bump-stop contact{'s' if len(starts) > 1 else ''}" in texts
    # the legend of the deflection panel covers no point of passive's trace and no contact mark
    box = ax.get_legend().get_window_extent(_renderer(fig))
    for ln in [*marks, next(ln for ln in ax.get_lines() if ln.get_label() == "passive")]:
        pts = ax.transData.transform(np.column_stack([ln.get_xdata(), ln.get_ydata()]))
        assert not box.count_contains(pts), ln.get_label()
    # one colour per controller, the same in every panel
    for a in fig.axes:
        traces = {ln.get_label(): _hex(ln) for ln in a.get_lines() if not ln.get_label().startswith("_")
                  and ln.get_marker() != "x" and "rattle" not in ln.get_label()}
        assert traces == {"passive": colour_of("passive"), "lqr (inner arc)": colour_of("lqr"),
                          "fuzzy-hinf (design balanced, inner arc)": colour_of("fuzzy-hinf")}, a.get_title()


def test_a_signal_zero_by_symmetry_draws_flat_and_a_real_one_fills_its_panel(tmp_path, figures):
    """A car with a symmetric track on a bump under both wheels: the roll acceleration is zero but for
    rounding, and its panel spans MIN_SPAN about 0 (the trace flat at 0), not the rounding noise blown
    up to fill it; a bump under the right wheels rolls the car, and that panel is autoscaled to its data."""
    from suspension.analysis.plots import MIN_SPAN

    car = tmp_path / "symmetric.toml"
    car.write_text("[vehicle]\nc_m = 0.75\nd_m = 0.75\n")
    for side, name in (("both", "sym"), ("right", "right")):
        out = tmp_path / name
        assert main(["--quiet", "simulate", "--config", str(car), "--controller", "lqr", "--road",
                     f"bump:height_m=0.03,side={side}", "--duration", "1", "--out", str(out)]) == 0
        ax = next(a for a in figures["panels.png"].axes if a.get_title() == "(f) roll acceleration")
        y = np.concatenate([ln.get_ydata() for ln in ax.get_lines() if ln.get_label().startswith("lqr")])
        lo, hi = ax.get_ylim()
        if side == "both":
            assert 0 < np.abs(y).max() < 1e-6  # zero but for rounding (the LQR gain's last digits)
            assert hi - lo == pytest.approx(MIN_SPAN["rad/s²"]) and abs(lo + hi) < 1e-6
        else:
            assert np.abs(y).max() > MIN_SPAN["rad/s²"]
            assert hi - lo < 1.2 * (y.max() - y.min())  # matplotlib's margins only


def test_titles_name_the_config_file_and_the_random_roads_seed(tmp_path, figures):
    """A run made with --config says so in every figure's title (its file name), and a random road
    its seed: two runs of other cars or other roads never carry the same title."""
    car = tmp_path / "my-sedan.toml"
    car.write_text("[vehicle]\nsprung_mass_kg = 1500.0\n")
    road = ["--road", "iso8608:C", "--seed", "3", "--speed", "20", "--duration", "0.5"]
    runs = {"panels.png": ["simulate", "--controller", "lqr", *road],
            "psd.png": ["compare", "--controllers", "passive,lqr", *road],
            "frequency.png": ["frequency", "--controller", "lqr", "--points", "20"],
            "scorecard.png": ["assess", "--controllers", "lqr", "--quick"]}
    for k, (png, argv) in enumerate(runs.items()):
        assert main(["--quiet", *argv, "--config", str(car), "--out", str(tmp_path / f"run{k}")]) == 0
        fig = figures[png]
        title = " ".join([fig._suptitle.get_text()] if fig._suptitle else [a.get_title() for a in fig.axes])
        title = title.replace("\n", " ")
        assert "config my-sedan.toml" in title, (png, title)
        if "--seed" in argv:
            assert "seed 3" in title and "20 m/s" in title, (png, title)
        if png == "psd.png":
            panels = figures["panels.png"]._suptitle.get_text().replace("\n", " ")
            assert "config my-sedan.toml" in panels and "seed 3" in panels, panels
    # a sweep's summary too
    study = tmp_path / "s.toml"
    study.write_text('[study]\nname = "heights"\nduration_s = 0.3\n[parameters]\ncontroller = "lqr"\n'
                     '"road.kind" = "bump"\n"road.height_m" = [0.02, 0.04]\n')
    assert main(["--quiet", "sweep", str(study), "--config", str(car), "--workers", "1", "--out",
                 str(tmp_path / "sw")]) == 0
    assert "config my-sedan.toml" in figures["summary.png"]._suptitle.get_text().replace("\n", " ")
    # and without --config no config is named
    assert main(["--quiet", "simulate", "--road", "mild", "--duration", "0.2", "--out", str(tmp_path / "d")]) == 0
    assert "config" not in figures["panels.png"]._suptitle.get_text()


def test_compare_names_the_design_file_it_flew(tmp_path, figures):
    """compare --design FILE: the legend says the file and compare.json records it, so the run is told
    apart from one on the preset's design."""
    import json
    import shutil

    from suspension.design.shipped import shipped_path, shipped_specs

    spec = next(s for s in shipped_specs() if s.name == "balanced")
    mine = tmp_path / "my-design.json"
    shutil.copy(shipped_path(Config().vehicle, spec), mine)
    out = tmp_path / "c"
    assert main(["--quiet", "compare", "--controllers", "passive,fuzzy-hinf", "--design", str(mine), "--road", "mild",
                 "--duration", "0.3", "--out", str(out)]) == 0
    legend = [t.get_text() for t in figures["panels.png"].legends[0].get_texts()]
    assert any("design file my-design.json" in t for t in legend), legend
    choices = json.loads((out / "compare.json").read_text())["controller_choices"]
    assert choices["fuzzy-hinf"]["design_file"] == str(mine) and choices["passive"]["design_file"] is None


def test_simulate_panels_title_names_the_road_speed_design_and_inner(tmp_path, figures, cache):
    out = tmp_path / "sim"
    assert main(["simulate", "--controller", "fuzzy-hinf", "--preset", "paper", "--inner", "ideal", "--road",
                 "bump:height_m=0.05", "--speed", "15", "--duration", "0.3", "--out", str(out)]) == 0
    title = figures["panels.png"]._suptitle.get_text()
    assert "fuzzy-hinf (design paper, inner ideal)" in title and "bump:height_m=0.05 at 15 m/s" in title


# ------------------------------------------------------------------ Fig. 6 and inner-loop tracking
def test_tracking_figure_draws_desired_minus_actual(tmp_path, figures, cache):
    out = tmp_path / "tr"
    assert main(["inner-loop", "tracking", "--controller", "lqr", "--duration", "0.4", "--out", str(out)]) == 0
    rows = _csv(out / "tracking.csv")
    desired = np.array([float(r["force_desired_FR"]) for r in rows])
    fig = figures["tracking.png"]
    a, b = fig.axes
    assert [ln.get_label() for ln in a.get_lines()] == ["desired force"]  # not three coinciding curves
    np.testing.assert_array_equal(a.get_lines()[0].get_ydata(), desired)
    for law in ("arc", "backstepping"):
        actual = np.array([float(r[f"force_{law}_FR"]) for r in rows])
        line = next(ln for ln in b.get_lines() if ln.get_label().startswith(law))
        np.testing.assert_allclose(line.get_ydata(), desired - actual, rtol=0, atol=1e-9)
        assert _hex(line) == LAW_COLOURS[law]
        assert f"RMS at FR {np.sqrt(np.mean((desired - actual) ** 2)):.3g} N" in line.get_label()
    title = fig._suptitle.get_text().replace("\n", " ")
    assert "lqr" in title and "malevolent road at 10 m/s" in title and "θ = 1.4" in title


def test_tracking_law_colours_do_not_swap_between_panels(tmp_path, figures):
    t = np.linspace(0.0, 1.0, 101)
    desired = np.sin(6 * t)
    actual = {"backstepping": desired - 0.02, "arc": desired - 0.01}
    tracked = {"backstepping": desired - 0.005, "arc": desired - 0.004}
    titles = plot_tracking(t, desired, actual, tmp_path / "t.png", tracked=tracked)
    fig = figures["t.png"]
    assert len(fig.axes) == 3 and [ax.get_title() for ax in fig.axes] == titles
    for ax, ref in zip(fig.axes[1:], (tracked, {k: desired for k in actual}), strict=True):
        for law in actual:
            line = next(ln for ln in ax.get_lines() if ln.get_label().startswith(law))
            assert _hex(line) == LAW_COLOURS[law]
            np.testing.assert_allclose(line.get_ydata(), ref[law] - actual[law])


# ------------------------------------------------------------------ Fig. 7 and inner-loop frequency
def test_inner_loop_bode_points_masses_and_band(tmp_path, figures):
    from suspension.analysis.innerloop import DEFAULT_POINTS, sweep_frequencies
    from suspension.cli import _INNER_LOOP_OPTIONS

    assert DEFAULT_POINTS >= 100 and len(sweep_frequencies()) == DEFAULT_POINTS
    assert _INNER_LOOP_OPTIONS["points"] == ("frequency", DEFAULT_POINTS)  # the CLI's default
    out = tmp_path / "bode"
    assert main(["inner-loop", "frequency", "--points", "4", "--out", str(out)]) == 0
    rows = _csv(out / "frequency.csv")
    assert len(rows) == 4
    fig = figures["bode.png"]
    mag = fig.axes[0]
    curves = [ln for ln in mag.get_lines() if ln.get_label().startswith("m = ")]
    assert len(curves) == 4 and all(len(ln.get_xdata()) == 4 for ln in curves)
    for ln in curves:  # the data drawn are the CSV's
        key = ln.get_label().replace("m = ", "").replace(" kg", "kg").replace(", ", "_").replace(" ", "_")
        np.testing.assert_array_equal(ln.get_ydata(), [float(r[f"magnitude_db_{key}"]) for r in rows])
    style = {ln.get_label().split(",")[0]: (ln.get_linestyle(), ln.get_marker()) for ln in curves}
    assert set(style) == {"m = 1300 kg", "m = 1500 kg"} and style["m = 1300 kg"] != style["m = 1500 kg"]
    assert style["m = 1300 kg"][0] != style["m = 1500 kg"][0] and style["m = 1300 kg"][1] != style["m = 1500 kg"][1]
    texts = _texts(fig)
    assert "±1 dB (the tracking band)" in texts and "+1 dB" in texts and "-1 dB" in texts
    assert "4 frequencies" in mag.get_title()


def test_reproduce_fig7_sweeps_the_default_points(monkeypatch):
    import suspension.paper.reproduce as rp

    seen = {}
    monkeypatch.setattr(rp, "frequency_response", lambda cfg, **kw: seen.update(kw) or {})
    rp._frequency(Config(), False, None)
    assert "freqs_hz" not in seen  # the sweep's default: DEFAULT_POINTS (>= 100)


def test_sweep_frequencies_refuses_a_bad_count():
    from suspension.analysis.innerloop import sweep_frequencies
    from suspension.exceptions import ParameterError

    for bad in (1, 10 ** 6, 2.5):
        with pytest.raises(ParameterError, match="--points"):
            sweep_frequencies(bad)
    assert main(["inner-loop", "frequency", "--points", "1", "--out", "/tmp/never-written-bode"]) == 2
    assert main(["inner-loop", "tracking", "--points", "5", "--out", "/tmp/never-written-tr"]) == 2


# ------------------------------------------------------------------ frequency --controllers
def test_frequency_controllers_rows_equal_the_single_controller_runs(tmp_path, figures, cache):
    opts = ["--points", "5", "--fmin-hz", "0.5", "--fmax-hz", "20", "--input", "RL"]
    assert main(["frequency", "--controllers", "passive,lqr,fuzzy-hinf", *opts, "--out", str(tmp_path / "all")]) == 0
    long = _csv(tmp_path / "all" / "frequency.csv")
    assert list(long[0])[:3] == ["controller", "rule", "frequency_hz"]
    fig = figures["frequency.png"]
    for name in ("passive", "lqr", "fuzzy-hinf"):
        assert main(["frequency", "--controller", name, *opts, "--out", str(tmp_path / name)]) == 0
        single = _csv(tmp_path / name / "frequency.csv")
        mine = [r for r in long if r["controller"] == name]
        assert len(mine) == len(single) == (16 * 5 if name == "fuzzy-hinf" else 5)
        for a, b in zip(mine, single, strict=True):
            assert {k: v for k, v in a.items() if k not in ("controller", "rule")} == \
                   {k: v for k, v in b.items() if k != "rule"}  # the same cells, every digit
            assert a["rule"] == b.get("rule", "")
    # one figure, one colour per controller in every panel; the comfort rule marked
    assert len(fig.axes) == 12
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "fuzzy-hinf (design balanced): comfort rule 1 (λ = 1 at every corner)" in legend
    assert "passive" in legend and "lqr" in legend
    body_rl = next(a for a in fig.axes if a.get_title() == "body accel RL")
    cols = {ln.get_label(): _hex(ln) for ln in body_rl.get_lines() if not ln.get_label().startswith("_")}
    assert cols["passive"] == colour_of("passive") and cols["lqr"] == colour_of("lqr")
    comfort = next(ln for ln in body_rl.get_lines() if "comfort rule" in ln.get_label())
    assert _hex(comfort) == colour_of("fuzzy-hinf") and comfort.get_linewidth() > 2
    rows1 = [r for r in mine if r["rule"] == "1"]
    np.testing.assert_allclose(comfort.get_ydata(), [20 * math.log10(float(r["body_accel_RL"])) for r in rows1])
    # the whole-car design's rules 2-16 share the clearance gain: their rows are one curve, drawn once, dashed
    fuzzy = [r for r in mine if r["rule"] != "1"]
    assert len({tuple(v for k, v in r.items() if k != "rule") for r in fuzzy}) == 5  # 15 rules, 5 points: one curve
    fuzzy_lines = [ln for ln in body_rl.get_lines() if _hex(ln) == colour_of("fuzzy-hinf")]
    assert len(fuzzy_lines) == 2
    clear = next(ln for ln in fuzzy_lines if "all-clearance" in ln.get_label())
    assert clear.get_linestyle() == "--" and "and the other 14 rules (the same gain)" in clear.get_label()


def test_frequency_output_draws_one_output_magnitude_and_phase(tmp_path, figures, cache):
    out = tmp_path / "one"
    assert main(["frequency", "--controllers", "lqr", "--output", "deflection_FR", "--points", "6",
                 "--out", str(out)]) == 0
    fig = figures["frequency.png"]
    mag, phase = fig.axes
    rows = _csv(out / "frequency.csv")
    lqr = next(ln for ln in mag.get_lines() if ln.get_label() == "lqr")
    np.testing.assert_allclose(lqr.get_ydata(), [20 * math.log10(float(r["deflection_FR"])) for r in rows])
    ref = next(ln for ln in mag.get_lines() if ln.get_label() == "passive (reference)")
    assert ref.get_linestyle() == "--" and _hex(ref) == colour_of("passive")
    np.testing.assert_allclose(phase.get_lines()[0].get_ydata(), [float(r["deflection_FR_phase_deg"]) for r in rows])
    assert "deflection FR" in mag.get_title()


@pytest.mark.parametrize("argv, match", [
    (["--controller", "lqr", "--controllers", "lqr"], "give one or the other"),
    (["--controllers", "lqr,backstepping"], "backstepping has no linear closed loop"),
    (["--controllers", "lqr,lqr"], "given twice"),
    (["--controllers", "lqr", "--output", "heave"], "invalid choice: 'heave'"),
    (["--controllers", "lqr", "--preset", "paper"], "take no LMI design"),
    (["--controllers", "fuzzy-hinf@paper,fuzzy-hinf"], "frequency takes controller names only"),
    (["--controllers", "mine=lqr"], "frequency takes controller names only"),
])
def test_frequency_controllers_refusals(tmp_path, capsys, argv, match):
    out = tmp_path / "never"
    try:
        code = main(["frequency", *argv, "--out", str(out)])
    except SystemExit as exc:  # argparse's own refusal
        code = exc.code
    assert code == 2
    assert match in capsys.readouterr().err and not out.exists()


# ------------------------------------------------------------------ a sweep's summary.png
def test_summary_has_a_column_of_panels_per_grid_axis_and_names_road_inner_design(tmp_path, figures, cache):
    from suspension.studies.study import parse_study
    from suspension.studies.sweep import SUMMARY_METRICS, run_study

    study = parse_study({"study": {"name": "two axes", "duration_s": 0.3},
                         "parameters": {"controller": ["passive", "lqr"], "inner": "arc", "road.kind": "bump",
                                        "road.height_m": [0.02, 0.05, 0.08], "road.speed_mps": [8.0, 12.0],
                                        "vehicle.sprung_mass_kg": [1400.0, 1500.0]}})
    path = run_study(study, tmp_path / "sw", executor="serial", progress=False)
    rows = _csv(path)
    fig = figures["summary.png"]
    axes_names = ["road.height_m", "road.speed_mps", "vehicle.sprung_mass_kg"]
    assert len(fig.axes) == len(axes_names) * len(SUMMARY_METRICS)
    top = fig.axes[:len(axes_names)]
    assert [a.get_xlabel() for a in top] == axes_names
    title = fig._suptitle.get_text()
    assert "road bump" in title and "inner loop arc" in title and "design" in title
    # the line against road.height_m: the others at their middle value (8 m/s, 1400 kg), no mean over them
    a = top[0]
    for ctrl in ("passive", "lqr"):
        line = next(ln for ln in a.get_lines() if ln.get_label() == ctrl)
        want = [float(r["rms_body_accel_FR"]) for h in (0.02, 0.05, 0.08) for r in rows
                if r["in.controller"] == ctrl and float(r["in.road.height_m"]) == h
                and float(r["in.road.speed_mps"]) == 8.0 and float(r["in.vehicle.sprung_mass_kg"]) == 1400.0]
        np.testing.assert_allclose(line.get_ydata(), want, rtol=1e-12)
        np.testing.assert_allclose(line.get_xdata(), [0.02, 0.05, 0.08])
        assert _hex(line) == colour_of(ctrl)


def test_summary_title_names_the_design_preset():
    from suspension.studies.study import parse_study
    from suspension.studies.sweep import _fixed_text

    study = parse_study({"parameters": {"controller": ["passive", "fuzzy-hinf"], "road.height_m": [0.02, 0.05]}})
    rows = [{"in.controller": c, "in.inner": "ideal", "in.road.kind": "bump", "in.road.height_m": h}
            for c in ("passive", "fuzzy-hinf") for h in (0.02, 0.05)]
    text = _fixed_text(study, rows, {"fuzzy-hinf": {"preset": "paper"}})
    # a speed the study does not set is the road's own, and the title says it too
    assert text == ("road bump (height_m swept, speed_mps 10 (the road's own)); inner loop ideal;"
                    " design fuzzy-hinf: paper")
    fast = [{**r, "in.road.speed_mps": 25.0} for r in rows]
    assert _fixed_text(study, fast, {}).startswith("road bump (height_m swept, speed_mps 25.0); inner loop ideal")


# ------------------------------------------------------------------ assess' scorecard.png
def test_scorecard_draws_every_target_and_dodges_the_controllers(tmp_path, figures, cache):
    from suspension.studies.assess import SCORECARD_PANEL_TARGETS, TARGETS, Condition, assess, plot_scorecard

    conds = [Condition("iso8608", 20.0, 2.0, road_class="B", seed=0),
             Condition("iso8608", 10.0, 2.0, road_class="E", seed=0),
             Condition("bump", 10.0, 1.5, height_m=0.02), Condition("kerb", 5.0, 1.5, height_m=0.08)]
    a = assess(Config(), "lqr,fuzzy-hinf", "ideal", conditions=conds)
    assert {t for ts in SCORECARD_PANEL_TARGETS.values() for t in ts} == set(TARGETS)
    plot_scorecard(a, tmp_path / "scorecard.png")
    fig = figures["scorecard.png"]
    texts = _texts(fig)
    for t in TARGETS:  # each target's limit is drawn and named
        assert any(x.startswith(t + " ") for x in texts), t
    # the verdicts at a glance, one line per controller
    for n in ("lqr", "fuzzy-hinf"):
        line = next(x for x in texts if x.startswith(f"{n}: T1 "))
        assert all(f"T{k} " in line for k in range(1, 9))
    # no contact number written over the points any more, and two controllers never at one x
    contacts = next(ax for ax in fig.axes if ax.get_ylabel().startswith("bump-stop contacts"))
    xs = [tuple(np.round(ln.get_xdata(), 6)) for ln in contacts.get_lines() if ln.get_marker() in ("o", "s")]
    assert len(xs) == 3 and len({x for pts in xs for x in pts}) == 3 * len(conds)
    # contacts above 1 read on labelled ticks (symlog 0, 1, 2, 5 ...), the top point off the frame
    ys = [y for ln in contacts.get_lines() if ln.get_marker() in ("o", "s") for y in ln.get_ydata()]
    assert max(ys) > 1
    ticks = [t for t in contacts.get_yticks() if contacts.get_ylim()[0] <= t <= contacts.get_ylim()[1]]
    labels = [contacts.yaxis.get_major_formatter()(t) for t in ticks]
    assert labels[:3] == ["0", "1", "2"] and sum(1 for t in ticks if t > 1) >= 2
    lo, hi = contacts.transData.transform([(0, contacts.get_ylim()[0]), (0, contacts.get_ylim()[1])])[:, 1]
    assert contacts.transData.transform((0, max(ys)))[1] < hi - 0.05 * (hi - lo)


def _summary_rows(study, metric):
    """Results rows of ``study`` made up here: each scenario's metrics from ``metric(scenario)``."""
    return [{**{f"in.{k}": v for k, v in s.items()}, "status": "ok", "rms_body_accel_FR": metric(s),
             "peak_deflection_ratio_max": 0.5 * metric(s)} for s in study.scenarios]


def test_summary_draws_a_zipped_axis_as_one_axis_and_tells_presets_apart(tmp_path, figures):
    from suspension.studies.study import parse_study
    from suspension.studies.sweep import SUMMARY_METRICS, _summary_plot

    zkey = "vehicle.spring_front_npm+vehicle.damper_front_nspm"
    study = parse_study({"study": {"name": "zipped"},
                         "parameters": {"controller": ["passive", "lqr", "fuzzy-hinf"], "preset": ["paper", "balanced"],
                                        zkey: [[14000.0, 1000.0], [18000.0, 1400.0], [22000.0, 1800.0]],
                                        "road.height_m": [0.02, 0.05]}})
    rows = _summary_rows(study, lambda s: s["vehicle.spring_front_npm"] / 1e4 + s["road.height_m"]
                         + (0.1 if s.get("preset") == "balanced" and s["controller"] == "fuzzy-hinf" else 0.0))
    _summary_plot(study, rows, tmp_path / "summary.png")
    fig = figures["summary.png"]
    assert len(fig.axes) == 2 * len(SUMMARY_METRICS)  # road.height_m and the zipped axis: two columns
    a = fig.axes[1]
    assert a.get_xlabel() == "vehicle.spring_front_npm / vehicle.damper_front_nspm"
    assert [t.get_text() for t in a.get_xticklabels()] == ["14000/1000", "18000/1400", "22000/1800"]
    lines = {ln.get_label(): ln for ln in a.get_lines()}
    # passive and lqr take no preset: one entry each; fuzzy-hinf once per preset, told apart by marker
    assert set(lines) == {"passive", "lqr", "fuzzy-hinf, balanced", "fuzzy-hinf, paper"}
    paper, bal = lines["fuzzy-hinf, paper"], lines["fuzzy-hinf, balanced"]
    np.testing.assert_allclose(paper.get_xdata(), [14000.0, 18000.0, 22000.0])
    np.testing.assert_allclose(paper.get_ydata(), [1.42, 1.82, 2.22])
    np.testing.assert_allclose(bal.get_ydata(), [1.52, 1.92, 2.32])
    assert _hex(paper) == _hex(bal) == colour_of("fuzzy-hinf")
    assert (paper.get_marker(), paper.get_linestyle()) != (bal.get_marker(), bal.get_linestyle())
    assert [t.get_text() for t in fig.legends[0].get_texts()] == sorted(lines)
    # one short title per panel; the note on the lines and bands once, over the legend under the figure
    assert [ax.get_title() for ax in fig.axes[:2]] == ["against road.height_m",
                                                      "against vehicle.spring_front_npm + vehicle.damper_front_nspm"]
    note = fig.legends[0].get_title().get_text()
    assert note.startswith("line: the other axes at their middle value (road.height_m = 0.02")


def _renderer(fig):
    """A renderer of the (saved, closed) figure, to measure its texts."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    return FigureCanvasAgg(fig).get_renderer()


def _inside(fig, artist):
    """The artist's drawn box lies wholly in the figure (nothing cut off at an edge)."""
    r = _renderer(fig)
    box, page = artist.get_window_extent(r), fig.bbox
    return box.x0 >= page.x0 - 0.5 and box.x1 <= page.x1 + 0.5 and box.y0 >= page.y0 - 0.5 and box.y1 <= page.y1 + 0.5


def test_tradeoff_title_is_whole_and_its_labels_do_not_overlap(tmp_path, figures):
    from suspension.paper.tradeoff import plot_tradeoff

    def point(system, family, parameter, x, y, contacts, certificate="certified"):
        return {"system": system, "family": family, "parameter": parameter, "certificate": certificate,
                "rms_body_accel_FR_on_mild": x, "peak_deflection_ratio_max_on_malevolent": y,
                "bumpstop_contacts_total_on_malevolent": contacts, "meets_both": False}

    pts = [point("passive", "passive", "", 0.49, 1.3, 4, "-"),
           point("lqr 0.02", "lqr", "0.02 m", 0.40, 1.10, 4, "linear gain"),
           point("lqr 0.04", "lqr", "0.04 m", 0.35, 1.20, 6, "linear gain"),
           point("fuzzy-hinf", "T-S fuzzy", "balanced (default)", 0.405, 1.105, 5)]
    plot_tradeoff(pts, tmp_path / "tradeoff.png")
    fig = figures["tradeoff.png"]
    ax = fig.axes[0]
    assert _inside(fig, ax.title) and ax.get_title().startswith("Comfort against clearance")
    r = _renderer(fig)
    boxes = {t.get_text(): t.get_window_extent(r) for t in ax.texts if "contacts" in t.get_text()}
    assert {"0.02 m (4 contacts)", "balanced (default) (5 contacts)"} <= set(boxes)
    assert not boxes["0.02 m (4 contacts)"].overlaps(boxes["balanced (default) (5 contacts)"])


def test_summary_title_of_a_long_monte_carlo_study_is_whole(tmp_path, figures):
    from suspension.studies.study import parse_study
    from suspension.studies.sweep import _summary_plot

    study = parse_study({"study": {"name": "a Monte Carlo study of every road roughness and speed of the fleet",
                                   "kind": "montecarlo", "samples": 20},
                         "parameters": {"controller": ["passive", "lqr"], "road.kind": "bump",
                                        "road.height_m": {"uniform": [0.02, 0.08]},
                                        "road.speed_mps": {"uniform": [5.0, 20.0]},
                                        "vehicle.sprung_mass_kg": {"normal": [1500.0, 50.0]},
                                        "vehicle.spring_front_npm": {"uniform": [15000.0, 25000.0]}}})
    _summary_plot(study, _summary_rows(study, lambda s: s["road.height_m"] * 10), tmp_path / "summary.png")
    fig = figures["summary.png"]
    assert _inside(fig, fig._suptitle)
    assert "spring_front_npm swept" in fig._suptitle.get_text() or "a Monte Carlo study" in fig._suptitle.get_text()


def test_a_simulate_draws_its_panels_without_pyplot(tmp_path):
    # issue 19 (warm simulate): a figure is a Figure on an Agg canvas; pyplot (its import and backend
    # selection) is not loaded by a run that only saves figures
    import subprocess
    import sys

    code = ("import sys; from suspension.cli import main; rc = main(['simulate', '--controller', 'passive',"
            f" '--road', 'mild', '--duration', '0.05', '--quiet', '--out', {str(tmp_path / 'o')!r}]);"
            " print(rc, 'matplotlib.pyplot' in sys.modules, 'matplotlib.figure' in sys.modules)")
    env = {k: v for k, v in __import__("os").environ.items() if k != "MPLBACKEND"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert out.stdout.split() == ["0", "False", "True"], out.stderr
    assert (tmp_path / "o" / "panels.png").stat().st_size > 10_000
