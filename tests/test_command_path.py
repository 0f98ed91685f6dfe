"""The continuous command path (issue 11): the outer law evaluated inside the integration and its
exact derivative, against finite differences of an independent reference, and what it does to
the cascade (the inner loop follows the outer loop, the frequency response is the loop's own)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import reference as ref
from shared import design_cache_dir
from suspension import Config, VehicleParams
from suspension import core as K
from suspension.actuators.base import IdealActuator
from suspension.actuators.hydraulic import HydraulicInnerLoop
from suspension.analysis.innerloop import SineForce, frequency_response
from suspension.controllers.pdc import PDCController, controller_record
from suspension.controllers.statefbk import lqr_gain
from suspension.model.batch import CarBatch
from suspension.model.fuzzy import RULES, Membership
from suspension.model.road import BumpRoad
from suspension.simulation.engine import simulate

CFG = Config()
CAP = CFG.actuator.force_limit_n


def _pdc(shape: str, limit: float = CAP) -> PDCController:
    k = lqr_gain(CFG.vehicle)
    g = np.stack([k * (1.0 + 0.05 * j) for j in range(16)])
    g = np.concatenate([g, np.linspace(-3e3, 3e3, 16).reshape(1, 4, 4).repeat(16, 0)], axis=2)
    return PDCController(g, Membership(0.02, 0.06, shape), limit, rules=RULES)


@pytest.mark.parametrize("shape", ["cosine", "linear"])
def test_desired_rate_is_the_time_derivative_of_the_outer_law(shape):
    # d/dt sat(sum_j h_j(x) K_j [x, y0]) along x' and y0', by central differences of the numpy
    # reference (tests/reference.py): the blend's own rate (h_j') included
    rng = np.random.default_rng(3)
    n = 40
    vehicles = [VehicleParams()] * n
    cb = CarBatch(vehicles)
    x = np.zeros((n, 14))
    x[:, 0:3] = rng.normal(0, [0.02, 0.01, 0.01], (n, 3))
    ys = np.einsum("nij,nj->ni", cb.T, x[:, 0:3])
    x[:, 3:7] = ys - rng.uniform(-0.07, 0.07, (n, 4))  # deflections in and out of the transition band
    x[:, 7:14] = rng.normal(0, 0.3, (n, 7))
    xdot = rng.normal(0, 1.0, (n, 14))
    xdot[:, 0:7] = x[:, 7:14]  # a real trajectory: the positions move with the rates
    y0 = rng.normal(0, 0.02, (n, 4))
    y0dot = rng.normal(0, 0.3, (n, 4))
    for limit in (CAP, 800.0):  # unsaturated, and saturating (the rate is 0 where the force is clipped)
        ctrl = _pdc(shape, limit)
        f, fd = K.pdc_rate_batch(x, xdot, y0, y0dot, cb.record, controller_record([ctrl] * n))
        h = 1e-7

        def law(t: float, ctrl: PDCController = ctrl, limit: float = limit) -> np.ndarray:
            return ref.pdc_force(ctrl.gains, ctrl.membership, RULES, limit, cb.T, x + t * xdot, y0 + t * y0dot)

        np.testing.assert_allclose(f, law(0.0), rtol=1e-10, atol=1e-7)
        numeric = (law(h) - law(-h)) / (2 * h)
        clipped = np.abs(law(0.0)) >= limit
        inside = ~clipped & (np.abs(law(h)) < limit) & (np.abs(law(-h)) < limit)
        np.testing.assert_allclose(fd[inside], numeric[inside], rtol=2e-5, atol=1e-2 * np.abs(numeric).max() * 1e-3)
        assert (fd[clipped] == 0).all()
        if limit == CAP:
            assert inside.all()
    # the blend's rate matters: without the h_j' term the derivative would be off in the band
    assert np.abs(fd).max() > 0


def test_continuous_arc_follows_a_sine_exactly_at_nominal_theta():
    # With theta = theta_nominal and no valve lag ARC's model compensation is exact, Z' = -c1 Z:
    # the steady response to a sine command is 0 dB, 0 deg at every frequency and mass. The
    # sampled path shows the command filter instead (its 2nd-order Butterworth phase at 10 Hz).
    fr = frequency_response(CFG, masses_kg=(1300.0, 1500.0), freqs_hz=[1.0, 10.0], settle_s=1.0, periods=1)
    for mag, ph in fr["curves"].values():
        assert np.abs(mag).max() < 1e-3 and np.abs(ph).max() < 1e-2  # RK4 at 1 ms: 3e-5 dB at 10 Hz
    sampled = replace(CFG, actuator=replace(CFG.actuator, command_path="filtered"))
    fr = frequency_response(sampled, masses_kg=(1300.0,), freqs_hz=[10.0], settle_s=1.0, periods=1)
    mag, ph = fr["curves"]["m = 1300 kg"]
    wn = 2 * np.pi * CFG.actuator.command_filter_hz
    w = 2 * np.pi * 10.0
    butter = np.degrees(np.angle(wn ** 2 / (-(w ** 2) + 1j * np.sqrt(2) * wn * w + wn ** 2)))
    hold = np.degrees(w * 1e-3 / 2)  # the zero-order hold's half-step delay
    assert ph[0] == pytest.approx(butter - hold, abs=0.2)


def test_a_valve_lag_shows_in_the_response_and_splits_the_masses():
    lagged = replace(CFG, actuator=replace(CFG.actuator, valve_time_constant_s=3e-3))
    fr = frequency_response(lagged, masses_kg=(1300.0, 1500.0), freqs_hz=[5.0, 10.0], settle_s=1.0, periods=1)
    (m1, p1), (m2, p2) = fr["curves"].values()
    assert np.abs(m1).max() > 0.3  # the lag breaks the exact compensation
    assert np.abs(m1 - m2).max() > 1e-3  # and the car's own motion enters: the masses differ


def test_command_signal_and_engine_paths_are_recorded():
    res = simulate(VehicleParams(), BumpRoad(0.0), SineForce(np.array([2.0]), 500.0),
                   HydraulicInnerLoop(CFG.actuator, CFG.arc, "arc"), duration_s=0.2)
    assert res.meta["command_path"] == "sampled"  # a Python controller on the stepped driver
    np.testing.assert_allclose(res["force_filtered"][:, 0], res["force_desired"][:, 0], rtol=0, atol=1e-9)
    res = simulate(VehicleParams(), BumpRoad(0.02, start_m=0.5), _pdc("cosine"), IdealActuator(CAP), duration_s=0.2)
    assert (res.meta["engine"], res.meta["command_path"]) == ("kernels-fused", "continuous")


def _design_controller(preset_name, tmp_path_factory):
    from suspension.design import DesignCache
    from suspension.registry import design_for, make_controller

    cache = DesignCache(design_cache_dir(tmp_path_factory))  # shared with the other modules
    return make_controller("fuzzy-hinf", CFG, design=design_for("fuzzy-hinf", CFG, preset=preset_name, cache=cache))


@pytest.mark.parametrize("preset_name", ["paper", "physical"])
def test_every_shipped_design_survives_the_hydraulic_actuator(preset_name, tmp_path_factory):
    # issue 11's acceptance: through ARC each preset performs like the ideal actuator the LMIs assume
    from suspension.model.road import preset
    from suspension.registry import make_inner
    from suspension.simulation.metrics import metrics

    ctrl = _design_controller(preset_name, tmp_path_factory)
    runs = {(road, inner): simulate(CFG.vehicle, preset(road), ctrl, make_inner(inner, CFG), duration_s=3.0)
            for road in ("mild", "malevolent") for inner in ("ideal", "arc")}
    m = {k: metrics(r) for k, r in runs.items()}
    for key in ("rms_body_accel_FR", "rms_force_FR"):
        assert m["mild", "arc"][key] == pytest.approx(m["mild", "ideal"][key], rel=0.10), key
    assert m["malevolent", "arc"]["bumpstop_contacts_total"] == m["malevolent", "ideal"]["bumpstop_contacts_total"]
    for c in ("FR", "FL", "RR", "RL"):
        key = f"peak_deflection_ratio_{c}"
        assert abs(m["malevolent", "arc"][key] - m["malevolent", "ideal"][key]) <= 0.05, key
    # the inner loop tracks the force the outer loop asked for: within 2 % RMS at every corner
    r = runs["mild", "arc"]
    err = np.sqrt(np.mean((r["force"][:, 0] - r["force_desired"][:, 0]) ** 2, axis=0))
    ref_rms = np.sqrt(np.mean(r["force_desired"][:, 0] ** 2, axis=0))
    assert (err / ref_rms <= 0.02).all(), err / ref_rms


class _OneStepSine(SineForce):
    """SineForce without ``command_signal``: the engine samples it step by step (counted)."""

    command_signal = None

    def __init__(self, freq_hz, amplitude_n):
        super().__init__(freq_hz, amplitude_n)
        self.calls = 0

    def __call__(self, obs, car):
        self.calls += 1
        return super().__call__(obs, car)


def test_a_command_signal_of_time_runs_in_blocks_with_the_numbers_of_one_step_at_a_time(monkeypatch):
    # issue 19 (Fig. 7's cost): SineForce's forces are known in advance, so a block of steps is one
    # compiled call; the numbers are those of the one-step path (the same kernel, the same times)
    freqs, inner = np.array([0.7, 3.0, 9.0]), HydraulicInnerLoop(CFG.actuator, CFG.arc, "arc")
    stepped = _OneStepSine(freqs, 800.0)
    ref = simulate([VehicleParams()] * 3, BumpRoad(0.02, start_m=0.3), stepped, inner, duration_s=0.6, block_steps=250)
    assert stepped.calls == 3 * 601  # three stage times a sample
    sine = SineForce(freqs, 800.0)
    monkeypatch.setattr(SineForce, "__call__", lambda self, obs, car: pytest.fail("sampled step by step"))
    blocks = []
    real = SineForce.command_signal
    monkeypatch.setattr(SineForce, "command_signal", lambda self, t: blocks.append(t.size) or real(self, t))
    res = simulate([VehicleParams()] * 3, BumpRoad(0.02, start_m=0.3), sine, inner, duration_s=0.6, block_steps=250)
    assert blocks == [3 * 250, 3 * 250, 3 * 101]  # one call per block of steps
    assert sorted(res.signals) == sorted(ref.signals)
    for name in ref.signals:
        assert np.array_equal(res.signals[name], ref.signals[name]), name


def test_command_signal_gives_what_the_controller_gives_at_each_time():
    from suspension.controllers.base import Observation

    sine, t = SineForce(np.array([0.3, 2.0, 7.5]), 650.0), np.array([0.0, 0.0005, 0.4375, 1.2345])
    f, r = sine.command_signal(t)
    assert f.shape == r.shape == (4, 3, 4)
    for q, tq in enumerate(t):
        obs = Observation(float(tq), np.zeros((3, 14)), np.zeros((3, 4)), np.zeros((3, 4)), np.zeros((3, 4)))
        assert np.array_equal(f[q], sine(obs, None)) and np.array_equal(r[q], sine.rate(obs, None))


def test_a_command_signal_of_the_wrong_shape_or_not_finite_is_refused_or_stops_its_scenario(monkeypatch):
    from suspension.exceptions import ControllerOutputError

    inner, real = HydraulicInnerLoop(CFG.actuator, CFG.arc, "arc"), SineForce.command_signal
    monkeypatch.setattr(SineForce, "command_signal", lambda self, t: (np.zeros((t.size, 4)), np.zeros((t.size, 4))))
    with pytest.raises(ControllerOutputError, match="command_signal's force has shape"):
        simulate(VehicleParams(), BumpRoad(0.0), SineForce(np.array([2.0]), 500.0), inner, duration_s=0.1)

    class NaNStepped(_OneStepSine):  # scenario 1's force is not finite: the one-step path's verdict
        def __call__(self, obs, car):
            u = super().__call__(obs, car)
            u[1] = np.nan
            return u

    def nan_block(self, t):
        f, r = real(self, t)
        f = f.copy()
        f[:, 1] = np.nan
        return f, r

    ref = simulate([VehicleParams()] * 2, BumpRoad(0.0), NaNStepped(np.array([2.0, 3.0]), 500.0), inner,
                   duration_s=0.2)
    monkeypatch.setattr(SineForce, "command_signal", nan_block)
    res = simulate([VehicleParams()] * 2, BumpRoad(0.0), SineForce(np.array([2.0, 3.0]), 500.0), inner,
                   duration_s=0.2)
    assert res.status == [r.replace("NaNStepped", "SineForce") for r in ref.status] and res.status[0] == "ok"
    assert "controller 'sine' (SineForce) returned a force that is not finite (nan N at FR)" in res.status[1]
