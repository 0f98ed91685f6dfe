"""End to end: `suspension reproduce` (quick variant) writes every file, computed by the run."""

import csv
import json
import struct
import subprocess
import sys

import pytest

from shared import design_cache_dir
from suspension.model.params import Config, VehicleParams
from suspension.paper.reproduce import reproduce

# one worker runs this module: its tests share one reproduction (the module fixture `run`)
pytestmark = pytest.mark.xdist_group("reproduce")

FILES = {"fig3.png", "fig4.png", "fig5.png", "fig6.png", "fig7.png", "metrics.csv", "metrics.md",
         "claims.json", "figures.json", "report.md", "report.html", "tradeoff.png", "tradeoff.csv", "assumptions.md"}


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    import os

    path = design_cache_dir(tmp_path_factory)  # shared with the other modules' designs
    old = os.environ.get("SUSPENSION_CACHE")
    os.environ["SUSPENSION_CACHE"] = str(path)
    yield path
    if old is None:
        os.environ.pop("SUSPENSION_CACHE")
    else:
        os.environ["SUSPENSION_CACHE"] = old


MESSAGES: list[str] = []  # the run's progress lines


@pytest.fixture(scope="module")
def run(cache, tmp_path_factory):
    out = tmp_path_factory.mktemp("rep") / "paper"
    rep = reproduce(Config(), out, quick=True, progress=MESSAGES.append)
    return out, rep


def test_progress_names_what_happens(run):
    """Each step names what it does; the designs are counted (a solve says which of them it is), a first
    run's compile is its own step, before the first simulation."""
    import re

    text = [m.split("] ", 1)[-1] for m in MESSAGES]
    assert text[0] == "T-S fuzzy H-infinity designs: 5 (shipped for the default car, else solved once and cached)"
    for t in text:
        if t.startswith("solving design"):
            assert re.fullmatch(r"solving design [1-5] of 5 \(.+; cached afterwards\) \.\.\.", t), t
    first_sim = next(i for i, t in enumerate(text) if t.startswith("simulating"))
    assert all(not t.startswith("compiling") for t in text[first_sim:])
    assert any(t.startswith("the comfort/clearance trade-off") for t in text)


def _png_size(path):
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", head[16:24])


def test_every_file_written(run):
    out, _ = run
    assert {p.name for p in out.iterdir() if p.name[0] != "."} == FILES
    for name in FILES:
        assert (out / name).stat().st_size > 500, name
    prov = json.loads((out / "claims.json").read_text())["provenance"]  # how the result was made
    assert prov["config"] == Config().to_dict() and prov["dt_s"] == 1e-3 and prov["engine"] == "numpy"


def test_figures_are_pngs_with_expected_panels(run):
    out, _ = run
    panels = json.loads((out / "figures.json").read_text())
    assert len(panels["fig3.png"]) == 6 and len(panels["fig4.png"]) == 6
    assert panels["fig3.png"][0].startswith("(a) FR corner acceleration")
    assert len(panels["fig5.png"]) == 8 and len(panels["fig7.png"]) == 2
    # Fig. 6: the desired force, then desired minus actual (not three coinciding force curves)
    assert panels["fig6.png"][0].startswith("(a) desired FR force")
    assert panels["fig6.png"][1].startswith("(b) desired minus actual FR force")
    assert panels["fig5.png"][0] == "mild road (0.03 m bump) at 10 m/s: FR actuator force"
    for fig in panels:
        w, h = _png_size(out / fig)
        assert w > 600 and h > 400
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") == 6  # self-contained


def test_figure_legends_name_the_design_and_the_inner_loop(run):
    from suspension.paper.reproduce import TS, _legend_labels

    _, rep = run
    assert _legend_labels(rep) == {"passive": "passive", "backstepping": "backstepping (inner arc)",
                                   TS: f"{TS} (design paper, inner arc)"}


def test_claims_are_computed_from_the_simulation(run):
    out, rep = run
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    m = {(r["system"], r["road"]): r for r in rows}
    c1 = next(c for c in rep.claims if c["id"] == "C1")
    ts = float(m[("T-S fuzzy H∞", "mild")]["rms_body_accel_FR"])
    bs = float(m[("backstepping", "mild")]["rms_body_accel_FR"])
    assert f"T-S {ts:.3f}" in c1["numbers"] and f"backstepping {bs:.3f}" in c1["numbers"]
    contacts = int(m[("passive", "malevolent")]["bumpstop_contacts_total"])
    c2 = next(c for c in rep.claims if c["id"] == "C2")
    assert f"passive {contacts}" in c2["numbers"] and contacts > 0
    report = (out / "report.md").read_text()
    for c in rep.claims:
        assert c["numbers"].replace("|", "\\|") in report


def test_holding_claims_asserted(run):
    """The claims that hold in this reproduction with Table 3's design, each asserted (the rest are
    in report.md with their numbers)."""
    _, rep = run
    holds = {c["id"]: c["holds"] for c in rep.claims}
    # C6's detail (C6b, the unfiltered desired force) holds since the inner loop tracks the outer law
    # itself (the continuous command path): with the sampled path's 50 Hz filter it did not
    # (tests/test_actuator.py keeps both)
    for cid in ("C1b", "C6", "C7"):
        assert holds[cid], cid
    assert next(c for c in rep.claims if c["id"] == "C6")["detail"]["holds"]
    # With Table 3's design the T-S car hits the stops on the malevolent bump (4 contacts, 1.29 of the
    # limit): C2 and C5 fail on it; its RMS force is 109 % of backstepping's (C5), its energy 112 % (C5b:
    # backstepping has its wheel damper, docs/assumptions.md); its tyre load is below backstepping's on
    # the malevolent bump (C3); C1 and C4 fail on the factor 1.25; T3: γ² = 554 against 333.
    for cid in ("C1", "C2", "C3", "C4", "C5", "C5b", "T3"):  # do not hold here; numbers in the report
        assert not holds[cid], cid


def _paper_controller(cache):
    from suspension.design import DesignCache
    from suspension.registry import controller_from_design, design_for

    cfg = Config()
    design = design_for("fuzzy-hinf", cfg, preset="paper", cache=DesignCache(cache))
    return design, controller_from_design(cfg, design)


def test_claims_are_judged_with_table_3s_design(run, cache):
    """Each claim's T-S figures are the paper preset's (Table 3's design as printed): its malevolent run,
    its 1.4θ tracking and its γ², computed here apart from the reproduction. The default design's
    differ on each (0 contacts, 0.83 of the limit), so a claim judged with it fails this."""
    from suspension.analysis.innerloop import tracking_study
    from suspension.model.road import preset
    from suspension.registry import make_inner
    from suspension.simulation.engine import simulate
    from suspension.simulation.metrics import metrics

    _, rep = run
    assert rep.design.spec.name == "paper" and rep.design.spec.rule_form == "per-rule"
    assert {c["design"] for c in rep.claims} == {"paper"}
    design, ctrl = _paper_controller(cache)
    cfg = Config()
    m = metrics(simulate(cfg.vehicle, preset("malevolent"), ctrl, make_inner("arc", cfg), duration_s=3.0))
    peak = max(m[f"peak_deflection_ratio_{c}"] for c in ("FR", "FL", "RR", "RL"))
    claims = {c["id"]: c for c in rep.claims}
    beyond = {c["id"]: c for c in rep.beyond}
    want = f"contacts: T-S {m['bumpstop_contacts_total']}, "
    assert want in claims["C2"]["numbers"] and f"limit: T-S {peak:.2f}, " in claims["C2"]["numbers"]
    assert want not in beyond["C2"]["numbers"]  # the default design keeps off the stops
    assert f"T-S contacts {m['bumpstop_contacts_total']}" in claims["C5"]["numbers"]
    err = tracking_study(cfg, ctrl, theta_factor=1.4, road="malevolent", duration_s=3.0)["errors"]
    ea, eb = err["arc"]["rms_error_filtered_n"], err["backstepping"]["rms_error_filtered_n"]
    c6 = f"ARC {ea:.1f} N, backstepping {eb:.1f} N"
    assert c6 in claims["C6"]["numbers"] and c6 not in beyond["C6"]["numbers"]
    assert f"γ² = {design.gamma ** 2:.1f}" in claims["T3"]["numbers"]


def test_the_claims_design_is_table_3s_whatever_the_config_overrides(cache):
    """A config's [design] overrides shape the designs beyond the paper; the claims' design stays
    Table 3's as printed (the shipped paper design, loaded, not solved)."""
    from suspension.design import DesignCache, preset_spec
    from suspension.paper.reproduce import table3_design

    cfg = Config.from_dict({"design": {"epsilon": 0.5, "membership": {"low_m": 0.01}}})
    d = table3_design(cfg, DesignCache(cache))
    assert d.spec == preset_spec("paper", cfg.vehicle, cfg.actuator.force_limit_n, actuator=cfg.actuator,
                                 arc=cfg.arc)
    assert d.spec.name == "paper" and d.spec.epsilon != 0.5


def test_the_default_design_is_shown_beyond_the_paper_and_not_counted(run):
    """The default design (DEFAULT_PRESET, whatever it is) runs in the T-S system's place in a separate
    section of report.md/.html, metrics.csv and claims.json, with the same metrics and criteria, and the
    tally counts the paper's claims only."""
    from suspension.design.presets import DEFAULT_PRESET
    from suspension.paper.reproduce import DEFAULT_TS, METRIC_COLUMNS, PAPER_SYSTEMS

    out, rep = run
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    paper = [r for r in rows if r["section"] == "paper"]
    assert {r["system"] for r in paper} == set(PAPER_SYSTEMS)
    assert {r["design"] for r in paper if r["system"] == "T-S fuzzy H∞"} == {"paper"}
    beyond = [r for r in rows if r["system"] == DEFAULT_TS]
    assert {r["road"] for r in beyond} == {"mild", "malevolent"}
    assert {(r["section"], r["design"]) for r in beyond} == {("beyond the paper", DEFAULT_PRESET)}
    for r in beyond:  # the same metrics as the paper's systems, every one a number
        for col in METRIC_COLUMNS:
            float(r[col])
    # claims.json: the same criteria with the default design, marked not counted
    data = json.loads((out / "claims.json").read_text())
    assert [c["id"] for c in data["beyond_the_paper"]] == [c["id"] for c in data["claims"]]
    assert all(c["counted"] is False and c["design"] == DEFAULT_PRESET for c in data["beyond_the_paper"])
    assert data["provenance"]["beyond_the_paper"]["design"] == DEFAULT_PRESET
    assert data["provenance"]["design"]["preset"] == "paper"  # the claims' design is the run's design
    # report: its own section after the claims, with the default design's numbers
    report = (out / "report.md").read_text()
    head = f"## Beyond the paper: the default design ({DEFAULT_PRESET}) in the T-S system's place"
    claims_at = report.index("## The paper's claims, judged with Table 3's design: ")
    assert claims_at < report.index(head)
    section = report[report.index(head):].split("\n## ", 1)[0]
    assert "Not counted in the claims above" in section
    c1 = next(c for c in rep.beyond if c["id"] == "C1")
    assert f"T-S {float(next(r for r in beyond if r['road'] == 'mild')['rms_body_accel_FR']):.3f}" in c1["numbers"]
    assert c1["numbers"].replace("|", "\\|") in section
    assert "Beyond the paper: the default design" in (out / "report.html").read_text()
    held = sum(c["holds"] for c in data["claims"])
    assert f"judged with Table 3's design: {held} of {len(data['claims'])} hold here" in report


def test_c6_and_c6b_are_one_result_counted_once(run):
    out, rep = run
    ids = [c["id"] for c in rep.claims]
    assert len(ids) == len(set(ids)) and "C6" in ids and "C6b" not in ids
    c6 = next(c for c in rep.claims if c["id"] == "C6")
    assert c6["detail"]["id"] == "C6b" and c6["detail"]["counted"] is False
    report = (out / "report.md").read_text()
    table = report.split("## The paper's claims", 1)[1].split("\n\n", 2)[1]  # the claims' table
    counted = [line for line in table.splitlines() if line.startswith("| C") or line.startswith("| T")]
    assert [line.split(" | ")[0][2:] for line in counted] == ids  # one counted row per claim, C6b not one
    assert "| ↳ C6b (detail of C6, not counted apart) |" in table


@pytest.mark.slow
def test_same_inputs_same_metrics_bit_for_bit(run, tmp_path):
    out, _ = run
    reproduce(Config(), tmp_path / "again", quick=True, progress=lambda m: None)
    for name in ("metrics.csv", "claims.json", "metrics.md", "report.md"):
        assert (tmp_path / "again" / name).read_bytes() == (out / name).read_bytes(), name


def test_metrics_csv_is_the_one_table_writer(run):
    """metrics.csv is outputs.table_text of the table (header: the first row's keys), and every cell
    reads back with Python's csv module to the table's value (floats exactly)."""
    from suspension.outputs import table_text

    out, rep = run
    text = (out / "metrics.csv").read_text(encoding="utf-8")
    assert text == table_text(rep.table, columns=list(rep.table[0]))
    read = list(csv.DictReader(text.splitlines()))
    assert len(read) == len(rep.table)
    for got, row in zip(read, rep.table, strict=True):
        assert list(got) == list(rep.table[0])
        for k, v in row.items():
            if isinstance(v, float):
                assert float(got[k]) == v, k
            else:
                assert got[k] == ("" if v is None else str(v)), k


@pytest.mark.slow
@pytest.mark.xdist_group("reproduce-rattle")  # its own reproduction (not the module's `run`): any worker
def test_claims_follow_the_inputs(cache, tmp_path):
    # With 0.2 m of rattle space nobody touches the stops: C2's passive half must fail, computed.
    rep = reproduce(Config(vehicle=VehicleParams(rattle_limit_m=0.2)), tmp_path / "r", quick=True,
                    progress=lambda m: None)
    c2 = next(c for c in rep.claims if c["id"] == "C2")
    assert "passive 0" in c2["numbers"] and not c2["holds"]


def test_failed_run_leaves_nothing(tmp_path):
    bad = tmp_path / "design.json"
    bad.write_text("{}")
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "suspension.cli", "reproduce", "--design", str(bad), "--out",
                        str(out)], capture_output=True, text=True)
    assert r.returncode == 2 and "missing key" in r.stderr
    assert not out.exists() and list(tmp_path.iterdir()) == [bad]


def test_tradeoff_points_are_the_simulations(run):
    from suspension.controllers.base import PassiveController
    from suspension.model.road import preset
    from suspension.registry import make_inner
    from suspension.simulation.engine import simulate
    from suspension.simulation.metrics import metrics

    out, rep = run
    rows = list(csv.DictReader((out / "tradeoff.csv").open()))
    assert [r["system"] for r in rows] == [p["system"] for p in rep.tradeoff]
    assert {r["family"] for r in rows} == {"passive", "lqr", "hinf + strut", "backstepping", "T-S fuzzy"}
    default = next(p for p in rep.tradeoff if p["system"].endswith("(default)"))
    # the balanced default keeps the passive car's road holding; it does not keep off the stops on the
    # malevolent bump (docs/assumptions.md, "The balanced design"), and the table says so
    assert default["certificate"] == "certified, blend covered"
    clearance = next(p for p in rep.tradeoff if "clearance" in p["system"] and p["family"] == "T-S fuzzy")
    assert clearance["meets_both"]
    assert not any("per-rule" in p["system"] for p in rep.tradeoff)  # quick: not solved (tests/test_clearance.py)
    # a point is the simulation's metric: passive through ARC, run apart
    cfg = Config()
    res = simulate(cfg.vehicle, preset("mild"), PassiveController(), make_inner("arc", cfg), duration_s=3.0)
    assert float(rows[0]["rms_body_accel_FR_on_mild"]) == metrics(res)["rms_body_accel_FR"]
    # the report says whether a single linear gain meets both, as the table does
    report = (out / "report.md").read_text()
    single = [p for p in rep.tradeoff if p["family"] in ("lqr", "hinf + strut") and p["meets_both"]]
    assert ("A single linear gain meets both" in report) == bool(single)
    assert "tradeoff.png" in json.loads((out / "figures.json").read_text())


def test_claims_follow_the_table(run):
    from copy import deepcopy

    from suspension.paper.reproduce import _claims

    _, rep = run
    table = deepcopy(rep.table)
    for row in table:
        if row["road"] == "malevolent":
            row["bumpstop_contacts_total"] = 0 if row["system"] != "passive" else 3
    c2 = next(c for c in _claims(table, rep.tracking, rep.frequency, rep.design) if c["id"] == "C2")
    assert c2["holds"] and "passive 3" in c2["numbers"]


def test_metrics_csv_speaks_metrics_json_names_with_the_same_values(run, tmp_path):
    """Issue 21: reproduce's metrics.csv names its metrics as metrics.json does (or by a rule of
    suspension.simulation.names), with the values of the same simulate run."""
    from suspension.cli import main
    from suspension.model.params import CORNERS
    from suspension.simulation.names import unit

    out, _ = run
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    assert main(["-q", "simulate", "--controller", "passive", "--road", "mild", "--out", str(tmp_path / "p")]) == 0
    sim = json.loads((tmp_path / "p" / "metrics.json").read_text())["metrics"]  # passive, ideal, 3 s: as reproduce
    row = next(r for r in rows if r["system"] == "passive" and r["road"] == "mild")
    metric_cols = [k for k in row if k not in ("system", "road", "section", "design")]
    for k in metric_cols:
        unit(k)  # a metric of metrics.json or named by a rule; anything else is refused
        if k.endswith("_change_from_passive_pct"):
            assert row[k] == ""  # passive against itself
        elif k == "peak_deflection_ratio_max":
            assert float(row[k]) == max(sim[f"peak_deflection_ratio_{c}"] for c in CORNERS)
        else:
            assert float(row[k]) == sim[k], k
    for old in ("rms_accel_FR", "force_rms_FR", "dynamic_tyre_load_FR"):
        assert old not in row
    bs = next(r for r in rows if r["system"] == "backstepping" and r["road"] == "mild")
    pct = 100 * (float(bs["rms_body_accel_FR"]) - sim["rms_body_accel_FR"]) / sim["rms_body_accel_FR"]
    assert float(bs["rms_body_accel_FR_change_from_passive_pct"]) == pytest.approx(pct, rel=1e-12)
    md = (out / "metrics.md").read_text()
    assert "| rms_body_accel_FR | m/s^2 |" in md and "| bumpstop_contacts_total | count |" in md
    trade = list(csv.DictReader((out / "tradeoff.csv").open()))
    # the trade-off runs passive through ARC (a zero command, a leak of ~1e-10 N), not the ideal actuator
    assert float(next(t for t in trade if t["system"] == "passive")["rms_body_accel_FR_on_mild"]) == \
        pytest.approx(sim["rms_body_accel_FR"], rel=1e-9)


def test_report_links_the_assumptions_instead_of_appending_them(run):
    out, _ = run
    report = (out / "report.md").read_text()
    assumptions = (out / "assumptions.md").read_text()
    from importlib import resources

    assert assumptions == resources.files("suspension").joinpath("data/assumptions.md").read_text()
    assert "[assumptions.md](assumptions.md)" in report
    assert "Where the paper was silent or wrong, and what this tool does\n" not in report  # not appended
    body = [line for line in assumptions.splitlines() if line.startswith("- **")]
    assert not any(line in report for line in body[:20])
    assert len(report) < 40_000
    # no sentence left unfinished: each prose line of the report ends as a sentence or a table row does
    for line in report.splitlines():
        text = line.strip()
        if text and not text.startswith(("|", "#", "!", "-", "*", "↳")) and len(text) > 60:
            assert text[-1] in ".:)*`", text
