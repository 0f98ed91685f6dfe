"""Outer controllers in simulation with an ideal actuator."""

import numpy as np
import pytest

from suspension import Config, preset
from suspension.controllers import make_controller
from suspension.engine import simulate
from suspension.metrics import metrics

CORNERS = ("FR", "FL", "RR", "RL")


@pytest.fixture(autouse=True)
def _cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("SUSPENSION_CACHE", str(tmp_path_factory.getbasetemp() / "design-cache"))


def _run(name, road, preset_name=None):  # None: the paper preset (a preset is refused for passive)
    cfg = Config()
    return metrics(simulate(cfg.vehicle, preset(road), make_controller(name, cfg, preset=preset_name),
                            duration_s=3.0))


def test_paper_fuzzy_hinf_beats_passive_comfort_on_mild():
    fz, pas = _run("fuzzy-hinf", "mild"), _run("passive", "mild")
    print("RMS FR accel: fuzzy", fz["rms_body_accel_FR"], "passive", pas["rms_body_accel_FR"])
    assert fz["rms_body_accel_FR"] < 0.5 * pas["rms_body_accel_FR"]
    assert fz["wk_rms_heave_accel"] < pas["wk_rms_heave_accel"]


def test_physical_fuzzy_hinf_keeps_rattle_limit_on_malevolent():
    fz = _run("fuzzy-hinf", "malevolent", "physical")
    assert fz["bumpstop_contacts_total"] == 0
    assert max(fz[f"peak_deflection_ratio_{c}"] for c in CORNERS) < 1


def test_what_does_not_hold_is_what_the_report_says():
    # Documented in docs/assumptions.md: the paper preset hits the stops on malevolent, and the
    # physical preset is less comfortable than passive on mild. If either changes, the docs must.
    assert _run("fuzzy-hinf", "malevolent")["bumpstop_contacts_total"] > 0
    assert _run("fuzzy-hinf", "mild", "physical")["rms_body_accel_FR"] > _run("passive", "mild")["rms_body_accel_FR"]


def test_lqr_and_hinf_run_and_stabilize():
    for name in ("lqr", "hinf"):
        m = _run(name, "mild")
        assert np.isfinite(m["rms_body_accel_FR"]) and m["force_peak_FR"] > 0
