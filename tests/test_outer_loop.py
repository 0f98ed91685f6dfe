"""Outer controllers in simulation with an ideal actuator."""

import numpy as np
import pytest

from shared import design_cache_dir
from suspension import Config, preset
from suspension.design import DesignCache
from suspension.registry import DESIGN_RULES, design_for, make_controller
from suspension.simulation.engine import simulate
from suspension.simulation.metrics import metrics

CORNERS = ("FR", "FL", "RR", "RL")


@pytest.fixture(autouse=True)
def _cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("SUSPENSION_CACHE", str(design_cache_dir(tmp_path_factory)))


def _controller(name, cfg, preset_name=None):  # None: the default preset (a preset is refused for passive)
    design = (design_for(name, cfg, preset=preset_name, cache=DesignCache.from_environment())
              if name in DESIGN_RULES else None)
    return make_controller(name, cfg, design=design)


def _run(name, road, preset_name=None):
    cfg = Config()
    return metrics(simulate(cfg.vehicle, preset(road), _controller(name, cfg, preset_name), duration_s=3.0))


# the default (balanced) keeps the passive car's road holding and gets 0.51 x on the mild bump;
# Table 3's comfort rule (paper, clearance) spends 1.5-2 x the tyre load for far less
@pytest.mark.parametrize("which, factor", [(None, 0.6), ("paper", 0.5), ("clearance", 0.5)])
def test_fuzzy_hinf_beats_passive_comfort_on_mild(which, factor):
    fz, pas = _run("fuzzy-hinf", "mild", which), _run("passive", "mild")
    print("RMS FR accel: fuzzy", fz["rms_body_accel_FR"], "passive", pas["rms_body_accel_FR"])
    assert fz["rms_body_accel_FR"] < factor * pas["rms_body_accel_FR"]
    assert fz["wk_rms_heave_accel"] < pas["wk_rms_heave_accel"]


def test_physical_fuzzy_hinf_keeps_rattle_limit_on_malevolent():
    fz = _run("fuzzy-hinf", "malevolent", "physical")
    assert fz["bumpstop_contacts_total"] == 0
    assert max(fz[f"peak_deflection_ratio_{c}"] for c in CORNERS) < 1


def test_what_does_not_hold_is_what_the_report_says():
    # Documented in docs/assumptions.md: the paper preset hits the stops on malevolent, and the
    # physical preset is less comfortable than passive on mild. If either changes, the docs must.
    assert _run("fuzzy-hinf", "malevolent", "paper")["bumpstop_contacts_total"] > 0
    assert _run("fuzzy-hinf", "mild", "physical")["rms_body_accel_FR"] > _run("passive", "mild")["rms_body_accel_FR"]


def test_lqr_gain_is_the_riccati_solution_and_stabilizes():
    # Independent of python-control: scipy's CARE with the same cost, K = -R^-1 (B' P + N').
    import scipy.linalg as sla

    from suspension.controllers.statefbk import LQR_WEIGHTS
    from suspension.model.plant import FullCar

    cfg = Config()
    car = FullCar(cfg.vehicle)
    m = car.minimal
    K = make_controller("lqr", cfg).gains[0]
    w = LQR_WEIGHTS
    Ct = car.k_t[:, None] * m.C_tyre  # the dynamic tyre load's state part
    Q = (m.C_accel.T @ m.C_accel + m.C_deflection.T @ m.C_deflection / w["deflection_ref_m"] ** 2
         + Ct.T @ Ct / w["tyre_load_ref_n"] ** 2)
    R = m.D_accel.T @ m.D_accel + np.eye(4) / w["force_ref_n"] ** 2
    N = m.C_accel.T @ m.D_accel
    P = sla.solve_continuous_are(m.A, m.B_u, Q, R, s=N)
    assert K == pytest.approx(-np.linalg.solve(R, m.B_u.T @ P + N.T), rel=1e-6, abs=1e-6)
    assert np.linalg.eigvals(m.A + m.B_u @ K).real.max() < -0.5  # closed-loop poles, 1/s


@pytest.mark.parametrize("weights", [None, {"deflection_ref_m": 0.002, "force_ref_n": 500.0, "accel": 2.0,
                                             "tyre_load_ref_n": 3000.0}])
def test_lqr_gain_is_python_controls_to_the_bit(weights):
    # lqr_gain solves the Riccati equation as control.lqr does without slycot (a second of
    # import saved); the numbers must stay those of control.lqr, bit for bit
    import control

    from suspension.controllers.statefbk import LQR_WEIGHTS, lqr_gain
    from suspension.model.plant import FullCar

    car = FullCar(Config().vehicle)
    m = car.minimal
    w = {**LQR_WEIGHTS, **(weights or {})}
    Ct = np.diag(car.k_t) @ m.C_tyre
    Q = (w["accel"] * m.C_accel.T @ m.C_accel + m.C_deflection.T @ m.C_deflection / w["deflection_ref_m"] ** 2
         + Ct.T @ Ct / w["tyre_load_ref_n"] ** 2)
    R = w["accel"] * m.D_accel.T @ m.D_accel + np.eye(4) / w["force_ref_n"] ** 2
    Q, R = (Q + Q.T) / 2, (R + R.T) / 2
    K, _, _ = control.lqr(m.A, m.B_u, Q, R, w["accel"] * m.C_accel.T @ m.D_accel, method="scipy")
    assert np.array_equal(lqr_gain(Config().vehicle, weights), -np.asarray(K))


def test_hinf_closed_loop_poles_are_stable_and_the_run_settles():
    cfg = Config()
    ctrl = _controller("hinf", cfg)
    from suspension.model.plant import FullCar

    m = FullCar(cfg.vehicle).minimal
    K = ctrl.gains[0]
    assert K.shape == (4, 18)
    # The road states only feed forward: the loop's poles are those of A + B K on the 14 plant states.
    assert np.linalg.eigvals(m.A + m.B_u @ K[:, :14]).real.max() < -0.5
    res = simulate(cfg.vehicle, preset("mild"), ctrl, duration_s=4.0)
    heave = np.abs(res["heave"][:, 0])
    assert heave[-200:].max() < 0.02 * heave.max()  # 3 s after the bump the body has settled
