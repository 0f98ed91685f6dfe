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
         "claims.json", "figures.json", "report.md", "report.html", "tradeoff.png", "tradeoff.csv"}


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


@pytest.fixture(scope="module")
def run(cache, tmp_path_factory):
    out = tmp_path_factory.mktemp("rep") / "paper"
    rep = reproduce(Config(), out, quick=True, progress=lambda m: None)
    return out, rep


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
    for fig in panels:
        w, h = _png_size(out / fig)
        assert w > 600 and h > 400
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") == 6  # self-contained


def test_claims_are_computed_from_the_simulation(run):
    out, rep = run
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    m = {(r["system"], r["road"]): r for r in rows}
    c1 = next(c for c in rep.claims if c["id"] == "C1")
    ts = float(m[("T-S fuzzy H∞", "mild")]["rms_accel_FR"])
    bs = float(m[("backstepping", "mild")]["rms_accel_FR"])
    assert f"T-S {ts:.3f}" in c1["numbers"] and f"backstepping {bs:.3f}" in c1["numbers"]
    contacts = int(m[("passive", "malevolent")]["bumpstop_contacts"])
    c2 = next(c for c in rep.claims if c["id"] == "C2")
    assert f"passive {contacts}" in c2["numbers"] and contacts > 0
    report = (out / "report.md").read_text()
    for c in rep.claims:
        assert c["numbers"].replace("|", "\\|") in report


def test_holding_claims_asserted(run):
    """The claims that hold in this reproduction, each asserted (the rest are in report.md)."""
    _, rep = run
    holds = {c["id"]: c["holds"] for c in rep.claims}
    # C6b holds since the inner loop tracks the outer law itself (the continuous command path):
    # with the sampled path's 50 Hz filter it did not (tests/test_actuator.py keeps both)
    for cid in ("C1b", "C6", "C6b", "C7"):
        assert holds[cid], cid
    # C5b held (T-S 37 % of backstepping's energy) only while backstepping's wheel hop was undamped;
    # with its wheel damper (docs/assumptions.md) backstepping uses less energy than T-S.
    # C2 fails on backstepping's contacts alone: the default T-S design keeps off the stops (issue 12)
    for cid in ("C1", "C2", "C3", "C4", "C5", "C5b", "T3"):  # do not hold here; numbers in the report
        assert not holds[cid], cid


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
    assert float(rows[0]["rms_accel_mild_FR"]) == metrics(res)["rms_body_accel_FR"]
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
            row["bumpstop_contacts"] = 0 if row["system"] != "passive" else 3
    c2 = next(c for c in _claims(table, rep.tracking, rep.frequency, rep.design) if c["id"] == "C2")
    assert c2["holds"] and "passive 3" in c2["numbers"]
