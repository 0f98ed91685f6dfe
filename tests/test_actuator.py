"""Hydraulic actuator and inner loops: tracking, robustness to theta, bounds, refusals."""

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shared import design_cache_dir
from suspension import Config, preset
from suspension.actuators.hydraulic import HydraulicInnerLoop
from suspension.analysis.innerloop import SineForce, fit_sine, frequency_response, tracking_study
from suspension.design import DesignCache
from suspension.exceptions import ParameterError
from suspension.model.params import ActuatorParams, ArcParams, VehicleParams
from suspension.model.road import BumpRoad
from suspension.registry import design_for, make_controller
from suspension.simulation.engine import simulate


@pytest.fixture(autouse=True)
def _cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("SUSPENSION_CACHE", str(design_cache_dir(tmp_path_factory)))


def test_open_valve_matches_merritt_closed_form():
    # Spool fixed open, piston still: F' = theta q2 x sqrt(Ps - F/A)  =>  closed-form F(t).
    p = ActuatorParams()
    inner = HydraulicInnerLoop(p, ArcParams(), "backstepping")
    x, a, ps = 2e-4, p.piston_area_m2, p.supply_pressure_pa
    k = p.theta * p.q2 * x
    # sqrt(Ps - F/A) = u: du/dt = -k/(2A) => u = sqrt(Ps) - k t /(2A)
    t = 0.01
    expected = a * (ps - (np.sqrt(ps) - k * t / (2 * a)) ** 2)
    s = inner.initial_state(1)
    dt = 1e-6
    for _ in range(int(t / dt)):
        fa = s[:, 0:4]
        head = np.maximum(ps - fa / a, 0)
        s[:, 0:4] = fa + dt * k * np.sqrt(head)  # the same model term the inner loop integrates
    got = s[0, 0]
    # the derivative the class computes agrees with the model at that state, the spool held at x:
    # with a valve lag the spool position is a state, so it can be set
    lagged = HydraulicInnerLoop(replace(p, valve_time_constant_s=1e-3), ArcParams(), "backstepping")
    s_lag = lagged.initial_state(1)
    s_lag[:, 0:4], s_lag[:, 16:20] = s[:, 0:4], x
    d = lagged.derivative(s_lag, np.zeros((1, 4)), np.zeros((1, 4)), np.zeros((1, 4)))
    assert d[0, 0] == pytest.approx(k * np.sqrt(ps - got / a), rel=1e-12)
    assert got == pytest.approx(expected, rel=1e-4)


def test_exact_theta_smooth_force_tracks_within_bound():
    cfg = Config()
    ctrl = SineForce(np.array([2.0]), 2000.0)
    res = simulate(cfg.vehicle, BumpRoad(0.0), ctrl, HydraulicInnerLoop(cfg.actuator, cfg.arc, "arc"),
                   duration_s=3.0)
    e = res["force"][:, 0] - res["force_filtered"][:, 0]
    print("ARC, exact theta, 2 kN 2 Hz sine: peak error", np.abs(e).max(), "N")
    assert np.abs(e).max() < 1.0  # < 0.05 % of the amplitude, and far inside sqrt(eps1/c1)
    assert np.sqrt(cfg.arc.epsilon1 / cfg.arc.c1) > 100


def test_arc_beats_backstepping_under_1p4_theta():
    cfg = Config()
    # the clearance design (the default until issue 18): its malevolent-bump forces are the largest
    design = design_for("fuzzy-hinf", cfg, preset="clearance", cache=DesignCache.from_environment())
    ctrl = make_controller("fuzzy-hinf", cfg, design=design)
    # the sampled command path: the force held over each step, through the 50 Hz command filter
    sampled = replace(cfg, actuator=replace(cfg.actuator, command_path="filtered"))
    out = tracking_study(sampled, ctrl, theta_factor=1.4, road="malevolent")
    arc, bs = out["errors"]["arc"], out["errors"]["backstepping"]
    print("RMS error vs filtered command: ARC", arc["rms_error_filtered_n"], "backstepping",
          bs["rms_error_filtered_n"])
    print("RMS error vs desired force:    ARC", arc["rms_error_n"], "backstepping", bs["rms_error_n"])
    assert arc["rms_error_filtered_n"] < 0.5 * bs["rms_error_filtered_n"]
    # What holds instead against the unfiltered desired force (command-filter lag included):
    # backstepping's faster-than-modelled actuator partly cancels the filter lag (docs/assumptions.md).
    assert bs["rms_error_n"] < arc["rms_error_n"]
    # the continuous command path (the default): the inner loop tracks the outer law itself, with
    # its exact derivative, and the paper's claim holds against the force the outer loop asked for
    out = tracking_study(cfg, ctrl, theta_factor=1.4, road="malevolent")
    arc, bs = out["errors"]["arc"], out["errors"]["backstepping"]
    print("continuous: RMS error vs desired force: ARC", arc["rms_error_n"], "backstepping", bs["rms_error_n"])
    assert arc["rms_error_n"] < 0.5 * bs["rms_error_n"]
    assert arc["rms_error_n"] == arc["rms_error_filtered_n"]  # no filter: the command is the desired force


class _CarriedStates(HydraulicInnerLoop):
    """Records the state the engine carries from step to step (after its post-step projection)."""

    def __init__(self, *args, **kw) -> None:
        super().__init__(*args, **kw)
        self.carried: list[np.ndarray] = []

    def project(self, s: np.ndarray) -> np.ndarray:
        out = super().project(s)
        self.carried.append(out.copy())
        return out


_THETA_CASES = dict(amp=st.floats(500, 12000), freq=st.floats(0.3, 12.0), theta=st.floats(0.5, 1.6),
                    r0=st.floats(0.6, 1.39), f0=st.floats(-3000, 3000))


# each example is a 1 s run on the numpy engine (a Python inner loop): 3 in the default suite, 9 more
# in the slow one
@settings(max_examples=3, deadline=None)
@given(**_THETA_CASES)
def test_theta_hat_stays_in_bounds(amp, freq, theta, r0, f0):
    _check_theta_hat_in_bounds(amp, freq, theta, r0, f0)


@pytest.mark.slow
@settings(max_examples=9, deadline=None)
@given(**_THETA_CASES)
def test_theta_hat_stays_in_bounds_many_cases(amp, freq, theta, r0, f0):
    _check_theta_hat_in_bounds(amp, freq, theta, r0, f0)


def _check_theta_hat_in_bounds(amp, freq, theta, r0, f0):
    p = ActuatorParams(theta=3.79e11 * theta)
    inner = _CarriedStates(p, ArcParams(eta=1e4), "arc")  # fast adaptation: hit the bounds
    orig = inner.initial_state

    def init(n):
        s = orig(n)
        s[:, 12:16] = r0
        s[:, 0:4] = f0
        return s
    inner.initial_state = init
    res = simulate(VehicleParams(), preset("malevolent"), SineForce(np.array([freq]), amp), inner, duration_s=1.0)
    r = np.array(inner.carried)[:, 0, 12:16]  # raw state theta_hat/theta_nominal, no signal clipping
    assert len(r) == res.time_s.size - 1  # every step went through the projection
    assert r.min() >= p.theta_min / p.theta_nominal and r.max() <= p.theta_max / p.theta_nominal
    # the recorded theta_hat is that state (to rounding), not a clipped copy of it
    assert res["theta_hat"][1:, 0] == pytest.approx(r * p.theta_nominal, rel=1e-15)
    assert np.all(np.isfinite(res["force"]))


def test_adaptation_rate_is_projected_at_the_bounds():
    # Proj[eta Z phi]: at theta_M and theta_m an outward rate is stopped, an inward one is not.
    p, g = ActuatorParams(), ArcParams()
    inner = HydraulicInnerLoop(p, g, "arc")
    zeros = np.zeros((4, 4))

    def rates(r, z, fcd):
        s = inner.initial_state(4)
        s[:, 12:16] = np.array(r)[:, None]
        s[:, 0:4] = np.array(z)[:, None]  # F_c = 0, so Z = F_a
        s[:, 8:12] = np.array(fcd)[:, None]  # F_c' sets the sign of phi
        # ARC's regressor at zero relative motion: phi = (F_c' - c1 Z) / theta_hat (eq. 46)
        phi = (s[:, 8:12] - g.c1 * s[:, 0:4]) / (s[:, 12:16] * p.theta_nominal)
        free = g.eta * (s[:, 0:4] / g.force_ref_n) * (p.theta_nominal * phi / g.force_ref_n)
        return inner.derivative(s, zeros, zeros, zeros)[:, 12:16], free

    hi, lo = inner.r_max, inner.r_min
    # rows: at theta_M pushed out, at theta_m pushed out, at theta_M pulled in, at theta_m pulled in
    d, free = rates([hi, lo, hi, lo], [-500.0, 500.0, -500.0, 500.0], [-1e6, -1e6, 1e6, 1e6])
    assert np.all(free[0] > 0) and np.all(free[1] < 0) and np.all(free[2] < 0) and np.all(free[3] > 0)
    assert np.all(d[0:2] == 0.0)
    assert np.array_equal(d[2:4], free[2:4])
    d, free = rates([1.0] * 4, [-500.0, 500.0, -500.0, 500.0], [-1e6, -1e6, 1e6, 1e6])
    assert np.all(free != 0) and np.array_equal(d, free)  # inside the bounds: the law's own rate


def test_relief_valve_and_supply_limit_act_on_the_raw_force_state():
    # The derivative itself stops the force at the relief setting and never takes the root of a
    # negative pressure margin, whatever the (raw, unclipped) state it is given.
    p = ActuatorParams()
    inner = HydraulicInnerLoop(p, ArcParams(), "arc")
    cap = inner.force_limit_n
    s = inner.initial_state(4)
    s[:, 0:4] = np.array([cap, -cap, 1.2 * p.supply_pressure_pa * p.piston_area_m2, 0.5 * cap])[:, None]
    push = np.array([1e6, -1e6, 1e6, 1e6])[:, None] * np.ones((1, 4))  # the command drives outwards
    s[:, 4:8] = push
    s[:, 8:12] = 1e9 * np.sign(push)  # and fast: the spool opens fully
    vel = np.zeros((4, 4))
    d = inner.derivative(s, push, vel, vel)[:, 0:4]
    assert np.all(np.isfinite(d))
    assert np.all(d[0] == 0) and np.all(d[1] == 0)  # the relief holds |F| at the cap
    assert np.all(d[2] == 0)  # beyond supply pressure the valve delivers no flow (no sqrt of < 0)
    assert np.all(d[3] > 0)  # below the cap the valve still pushes


def test_no_pressure_above_supply_or_nan_at_spool_saturation():
    p = ActuatorParams(spool_limit_m=5e-5)  # a small valve saturates constantly
    inner = _CarriedStates(p, ArcParams(), "arc")
    res = simulate(VehicleParams(), preset("malevolent"), SineForce(np.array([5.0]), 20000.0), inner,
                   duration_s=2.0)
    fa = np.array(inner.carried)[:, 0, 0:4]  # the force state carried between steps
    assert np.all(np.isfinite(fa))
    assert np.abs(fa).max() <= p.pressure_margin * p.supply_pressure_pa * p.piston_area_m2 * (1 + 1e-12)
    assert np.abs(res["force"]).max() > 0.98 * inner.force_limit_n  # the run really reached the relief
    assert np.abs(res["spool"]).max() <= p.spool_limit_m


def test_frequency_response_flat_over_band():
    fr = frequency_response(Config(), freqs_hz=[0.1, 1.0, 10.0], periods=1, settle_s=2.0)
    for label, (mag, ph) in fr["curves"].items():
        print(label, "magnitude dB", mag, "phase deg", ph)
        assert np.all(np.abs(mag) < 1.0)
        assert np.all(ph > -30) and np.all(ph <= 1)


def test_fit_sine_recovers_phasor():
    t = np.linspace(0, 2, 2001)
    y = 3 * np.cos(2 * np.pi * 1.5 * t + 0.4) + 0.2
    assert fit_sine(t, y, 1.5) == pytest.approx(3 * np.exp(0.4j), rel=1e-9)


@pytest.mark.parametrize("kw,needle", [
    ({"theta_min": 6e11}, "theta_min"),
    ({"supply_pressure_pa": -1.0}, "supply_pressure_pa"),
    ({"piston_area_m2": 0.0}, "piston_area_m2"),
    ({"spool_limit_m": 0.0}, "spool_limit_m"),
])
def test_bad_actuator_parameters(kw, needle):
    with pytest.raises(ParameterError, match=needle):
        ActuatorParams(**kw)


def test_bad_gains():
    with pytest.raises(ParameterError, match="arc.c1"):
        ArcParams(c1=-1.0)
    with pytest.raises(ParameterError, match="arc.eta"):
        ArcParams(eta=-1.0)


def test_valve_lag_option_slows_tracking_but_stays_bounded():
    cfg = Config()
    errs = {}
    for tau in (0.0, 0.003):
        act = ActuatorParams(valve_time_constant_s=tau)
        inner = HydraulicInnerLoop(act, cfg.arc, "arc")
        assert inner.n_states == (20 if tau else 16)
        res = simulate(cfg.vehicle, BumpRoad(0.0), SineForce(np.array([3.0]), 2000.0), inner, duration_s=2.0)
        errs[tau] = np.sqrt(np.mean((res["force"] - res["force_filtered"]) ** 2))
        assert np.all(np.isfinite(res["force"]))
    assert errs[0.003] > errs[0.0]  # a lagging valve cannot track as closely
    assert errs[0.003] < 200.0
