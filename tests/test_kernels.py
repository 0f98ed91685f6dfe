"""The compiled core (suspension.core) against independent numpy references (tests/reference.py),
component by component (hypothesis: random states through every branch), the package's Python
API as the same numbers, end to end against both engines, batch mixing, divergence, and the
pure-Python (NUMBA_DISABLE_JIT=1) path."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import reference as ref
from suspension import Config, VehicleParams, preset
from suspension import core as K
from suspension.actuators.base import IdealActuator
from suspension.actuators.hydraulic import HydraulicInnerLoop
from suspension.actuators.records import actuator_record
from suspension.controllers.backstepping import BacksteppingController
from suspension.controllers.base import Observation
from suspension.controllers.pdc import PDCController, controller_record
from suspension.controllers.statefbk import lqr_gain
from suspension.model.batch import CarBatch
from suspension.model.fuzzy import RULES, Membership, rule_weights
from suspension.model.road import ISO8608Road, Road
from suspension.simulation.engine import simulate
from suspension.simulation.fastpath import simulate_fast
from suspension.simulation.metrics import metrics, metrics_from_signals, metrics_of_results, wk_sos
from suspension.simulation.run import simulate_fused, simulate_stepped

CFG = Config()
CAP = CFG.actuator.force_limit_n
PROPS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])

VEHICLES = [VehicleParams(), VehicleParams(sprung_mass_kg=1500.0, a_m=1.1, d_m=0.75),
            VehicleParams(bump_stops=False), VehicleParams(tyre_liftoff=False),
            VehicleParams(bump_stops=False, tyre_liftoff=False, rattle_limit_m=0.05),
            VehicleParams(rattle_limit_m=0.05, bumpstop_damping_nspm=3000.0, unsprung_rear_kg=45.0)]


def _lqr() -> np.ndarray:
    # (4,14); without the tyre-load term: a gain soft on the wheels, whose runs reach the bump stops
    # and lift a tyre (test_accumulators_equal_metrics_on_recorded_runs needs both)
    return lqr_gain(CFG.vehicle, {"tyre_load_ref_n": 1e7})


LQR_K = _lqr()


def _pdc(rules: int, shape: str = "cosine", road: bool = True, limit: float = CAP, scale: float = 1.0,
         name: str = "pdc") -> PDCController:
    """A stabilizing synthetic PDC: the LQR gain varied per rule (no LMI solve in the tests)."""
    g = np.stack([LQR_K * scale * (1.0 + 0.04 * j) for j in range(rules)])
    if road:
        g = np.concatenate([g, np.linspace(-2e3, 2e3, 16).reshape(1, 4, 4).repeat(rules, 0)], axis=2)
    rl = RULES if rules == 16 else np.ones((1, 4))
    return PDCController(g, Membership(0.02, 0.06, shape), limit, rules=rl, name=name)


def _rel(got: np.ndarray, want: np.ndarray) -> float:
    scale = np.abs(want).max()
    return float(np.abs(got - want).max() / scale) if scale > 0 else float(np.abs(got).max())


def _assert_signals(got, want, names, tol=1e-12, rows=slice(None), col=slice(None)):
    for name in names:
        err = _rel(got[name][rows, col], want[name][rows, col])
        assert err < tol, (name, err)


# ============================================================================ component properties
@st.composite
def plant_case(draw):
    n = draw(st.integers(1, 8))
    idx = draw(st.lists(st.integers(0, len(VEHICLES) - 1), min_size=n, max_size=n))
    seed = draw(st.integers(0, 2 ** 32 - 1))
    return [VEHICLES[i] for i in idx], np.random.default_rng(seed)


@PROPS
@given(plant_case())
def test_plant_rhs_equals_the_reference_car(case):
    vehicles, rng = case
    n = len(vehicles)
    cb = CarBatch(vehicles)
    x = np.empty((n, 14))
    x[:, 0:3] = rng.normal(0, [0.05, 0.03, 0.03], (n, 3))
    x[:, 7:14] = rng.normal(0, 1.0, (n, 7))
    ys = np.einsum("nij,nj->ni", cb.T, x[:, 0:3])
    # deflection through every branch: free, in contact in compression and in extension
    lim = cb.limit
    d = rng.choice([-1.0, 1.0], (n, 4)) * lim * rng.choice([0.3, 0.99, 1.01, 1.6], (n, 4))
    x[:, 3:7] = ys - d
    # tyre: loaded, slightly unloaded, lifted off (k_t (y0 - z_u) below -static load)
    tyre = rng.choice([0.005, -0.01, -0.05], (n, 4)) * rng.uniform(0.5, 1.5, (n, 4))
    y0 = x[:, 3:7] + tyre
    u = rng.uniform(-1.2 * CAP, 1.2 * CAP, (n, 4))
    want = ref.plant_forces(vehicles, x, u, y0)
    dx, out = K.plant_rhs_batch(x, u, y0, cb.record)
    np.testing.assert_array_equal(dx[:, 0:7], x[:, 7:14])
    for got, key in ((dx[:, 7:10], "qbdd"), (dx[:, 10:14], "zudd"), (out[:, K.O_YSDD], "ysdd"),
                     (out[:, K.O_DEFL], "deflection"), (out[:, K.O_DEFL_RATE], "deflection_rate"),
                     (out[:, K.O_TYRE], "tyre_force"), (out[:, K.O_BUMP], "bumpstop_force")):
        # the stop's force is k (|d| - limit): at 1.01 x the limit the subtraction loses two digits
        tol = 1e-11 if key == "bumpstop_force" else 1e-13
        np.testing.assert_allclose(got, want[key], rtol=tol, atol=1e-13 * np.abs(want[key]).max(), err_msg=key)
    np.testing.assert_array_equal(out[:, K.O_CONTACT] == 1.0, want["contact"])
    np.testing.assert_allclose(out[:, K.O_RELACC], want["ysdd"] - want["zudd"], rtol=1e-13,
                               atol=1e-13 * np.abs(want["ysdd"]).max())
    api = cb.forces(x, u, y0)  # the Python API maps the core's rows to the right names
    for key in want:
        np.testing.assert_allclose(api[key], want[key], rtol=1e-13, atol=1e-13 * np.abs(want[key]).max(),
                                   err_msg=key)


ACTUATORS = [
    (CFG.actuator, CFG.arc),
    (replace(CFG.actuator, theta=1.4 * CFG.actuator.theta_nominal), CFG.arc),
    (replace(CFG.actuator, kf=3.0, theta=0.7 * CFG.actuator.theta_nominal), replace(CFG.arc, eta=50.0)),
    (replace(CFG.actuator, valve_time_constant_s=2e-3), CFG.arc),
    (replace(CFG.actuator, valve_time_constant_s=5e-3, kf=-2.0, spool_limit_m=2e-4), replace(CFG.arc, c1=300.0)),
]


@st.composite
def actuator_case(draw):
    n = draw(st.integers(1, 8))
    items = []
    for _ in range(n):
        a, g = ACTUATORS[draw(st.integers(0, len(ACTUATORS) - 1))]
        items.append(HydraulicInnerLoop(a, g, draw(st.sampled_from(["arc", "backstepping"]))))
    return items, np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))


@PROPS
@given(actuator_case())
def test_actuator_rhs_equals_hydraulic_inner_loop(case):
    inners, rng = case
    n = len(inners)
    act = actuator_record(inners)
    s = np.zeros((n, 20))
    for b, il in enumerate(inners):
        cap, p = il.force_limit_n, il.actuator
        # F_a: inside, exactly at and beyond the relief cap, both signs
        s[b, 0:4] = rng.choice([-1.1, -1.0, -0.5, 0.0, 0.3, 1.0, 1.05], 4) * cap
        s[b, 4:8] = rng.uniform(-cap, cap, 4)
        s[b, 8:12] = rng.normal(0, 1e6, 4) * rng.choice([1e-3, 1.0, 10.0], 4)  # large F_c': spool saturates
        r = rng.uniform(il.r_min - 0.2, il.r_max + 0.2, 4)  # theta_hat inside, at and past both bounds
        r[rng.random(4) < 0.3] = il.r_min
        r[rng.random(4) < 0.3] = il.r_max
        s[b, 12:16] = r
        s[b, 16:20] = rng.uniform(-1.5, 1.5, 4) * p.spool_limit_m
    u_des = rng.uniform(-1.2, 1.2, (n, 4)) * CAP
    v = rng.normal(0, 1.0, (n, 4))
    a = rng.normal(0, 50.0, (n, 4))
    ds, spool, th = K.actuator_rhs_batch(s, u_des, v, a, act)
    for b, il in enumerate(inners):
        rf = ref.HydraulicReference(il.actuator, il.arc, il.law)
        sb = s[b:b + 1, :il.n_states]
        want = rf.derivative(sb.copy(), u_des[b:b + 1], v[b:b + 1], a[b:b + 1])[0]
        np.testing.assert_allclose(ds[b, :il.n_states], want, rtol=1e-13, atol=0, err_msg=il.law)
        if not il.lag:
            assert (ds[b, 16:20] == 0).all()
        np.testing.assert_allclose(spool[b], rf.spool(sb.copy(), v[b:b + 1], a[b:b + 1])[0], rtol=1e-13, atol=0)
        if il.law == "arc":
            np.testing.assert_array_equal(th[b], s[b, 12:16] * il.actuator.theta_nominal)
        np.testing.assert_array_equal(K.actuator_force_batch(s[b:b + 1], u_des[b:b + 1], actuator_record([il])),
                                      rf.force(sb))
        sp = s[b:b + 1].copy()
        K.project_batch(sp, actuator_record([il]))
        np.testing.assert_array_equal(sp[:, :16], rf.project(sb.copy())[:, :16])
        # the Python API is the core
        np.testing.assert_array_equal(il.derivative(sb.copy(), u_des[b:b + 1], v[b:b + 1], a[b:b + 1])[0],
                                      ds[b, :il.n_states])
        sig = il.signals(sb.copy(), u_des[b:b + 1], v[b:b + 1], a[b:b + 1])
        np.testing.assert_array_equal(sig["spool"][0], spool[b])
        np.testing.assert_array_equal(il.force(sb), rf.force(sb))
        np.testing.assert_array_equal(il.project(sb.copy())[:, :16], rf.project(sb.copy())[:, :16])


def test_actuator_branches_are_reached():
    # states built to sit in each branch the property test samples: spool saturation, relief, projection
    il = HydraulicInnerLoop(CFG.actuator, CFG.arc, "arc")
    s = il.initial_state(4)
    s[0, 8:12] = 1e7  # huge F_c': spool at its limit
    s[1, 0:4], s[1, 4:8] = il.force_limit_n, 2 * il.force_limit_n  # at the cap, pushing on: relief
    s[2, 0:4], s[2, 4:8] = -il.force_limit_n, -2 * il.force_limit_n  # the same, the other sign
    s[3, 12:16], s[3, 4:8] = il.r_min, 5e3  # adaptation at its lower bound, driven further down
    zero = np.zeros((4, 4))
    ds, spool, _ = K.actuator_rhs_batch(s, zero, zero, zero, actuator_record([il] * 4))
    rf = ref.HydraulicReference(il.actuator, il.arc, "arc")
    np.testing.assert_allclose(ds[:, :16], rf.derivative(s, zero, zero, zero), rtol=1e-13, atol=0)
    assert (np.abs(spool[0]) == il.actuator.spool_limit_m).all()
    assert (ds[1:3, 0:4] == 0).all() and (ds[3, 12:16] == 0).all()
    assert (il.derivative(s, zero, zero + 1.0, zero)[3, 12:16] == 0).all()


def test_ideal_actuator_is_the_clipped_desired_force():
    act = actuator_record([IdealActuator(5000.0), (None, None, "ideal"), (CFG.actuator, None, "ideal")])
    u = np.array([[-9e3, 1e3, 6e3, 2e4]] * 3)
    got = K.actuator_force_batch(np.zeros((3, 20)), u, act)
    np.testing.assert_array_equal(got, [np.clip(u[0], -5000, 5000), u[0], np.clip(u[0], -CAP, CAP)])
    ds, _, _ = K.actuator_rhs_batch(np.ones((3, 20)), u, u, u, act)
    assert (ds == 0).all()


PDCS = [_pdc(16, "cosine"), _pdc(16, "linear", road=False), _pdc(1, road=True), _pdc(1, road=False),
        _pdc(16, "linear", scale=20.0, limit=3000.0),  # saturates
        PDCController(LQR_K[None], None, CAP, rules=np.ones((1, 4)), name="lqr"), None]


@st.composite
def pdc_case(draw):
    n = draw(st.integers(1, 8))
    ctrls = [PDCS[draw(st.integers(0, len(PDCS) - 1))] for _ in range(n)]
    veh = [VEHICLES[draw(st.integers(0, len(VEHICLES) - 1))] for _ in range(n)]
    return ctrls, veh, np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))


@PROPS
@given(pdc_case())
def test_pdc_force_equals_the_reference_blend(case):
    ctrls, vehicles, rng = case
    n = len(ctrls)
    cb = CarBatch(vehicles)
    x = np.empty((n, 14))
    x[:, 0:3] = rng.normal(0, [0.03, 0.02, 0.02], (n, 3))
    x[:, 7:14] = rng.normal(0, 0.5, (n, 7))
    ys = np.einsum("nij,nj->ni", cb.T, x[:, 0:3])
    x[:, 3:7] = ys - rng.uniform(-0.09, 0.09, (n, 4))  # deflections across the whole membership
    y0 = rng.normal(0, 0.03, (n, 4))
    got = K.pdc_force_batch(x, y0, CarBatch(vehicles).record, controller_record(ctrls))
    for b, c in enumerate(ctrls):
        if c is None:
            assert (got[b] == 0).all()
            continue
        want = ref.pdc_force(c.gains, c.membership, np.asarray(c.rules, dtype=float), c.force_limit_n,
                             cb.T[b:b + 1], x[b:b + 1], y0[b:b + 1])[0]
        np.testing.assert_allclose(got[b], want, rtol=1e-12, atol=1e-9)
        obs = Observation(0.0, x[b:b + 1], y0[b:b + 1], np.zeros((1, 4)), np.zeros((1, 4)))
        np.testing.assert_array_equal(c(obs, CarBatch(vehicles[b])), got[b:b + 1])  # the API is the core
    h = rng.uniform(-0.09, 0.09, (5, 4))
    for m in (Membership(0.02, 0.06, "cosine"), Membership(0.01, 0.05, "linear")):
        np.testing.assert_allclose(m.accel(h), ref.membership(m, h), rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(rule_weights(h, m), ref.rule_weights(h, m, RULES), rtol=1e-13, atol=1e-15)


def test_pdc_saturates():
    c = PDCS[4]
    x = np.zeros((1, 14))
    x[0, 7] = 2.0
    u = K.pdc_force_batch(x, np.zeros((1, 4)), CarBatch(VehicleParams()).record, controller_record([c]))
    assert np.abs(u).max() == 3000.0


# ============================================================================= metrics, one definition
def test_accumulators_equal_metrics_on_recorded_runs():
    roads = [preset("malevolent"), ISO8608Road("E", seed=3, length_m=60)]
    runs = [simulate(VehicleParams(), roads, _pdc(16), HydraulicInnerLoop(CFG.actuator, CFG.arc, "arc"),
                     duration_s=1.5),
            simulate([VehicleParams(), VehicleParams(tyre_liftoff=False)], preset("malevolent"),
                     PDCS[5], IdealActuator(CAP), duration_s=1.5)]
    seen_contacts = seen_off = False
    for res in runs:
        got = metrics_of_results(res)
        for i in range(res.n_scenarios):
            want = metrics(res, i)
            assert list(got[i]) == list(want)  # same names, same order
            for key, value in want.items():
                assert got[i][key] == pytest.approx(value, rel=1e-12, abs=1e-15), key
            seen_contacts |= want["bumpstop_contacts_total"] > 0
            seen_off |= want["time_tyre_off_s_FR"] > 0
    assert seen_contacts and seen_off
    # without deflection_rate (a fastpath recording) the energy uses the gradient, as metrics.metrics
    from suspension.simulation.results import Results

    res = runs[0]
    sig = {k: v for k, v in res.signals.items() if k != "deflection_rate"}
    cut = Results(res.time_s, sig, {k: res.units[k] for k in sig}, res.labels, res.meta)
    want, got = metrics(cut, 1), metrics_of_results(cut)[1]
    assert want["actuator_energy_j_total"] > 0 and "rms_deflection_rate_FR" not in got
    assert got == pytest.approx(want, rel=1e-12, abs=1e-15)


# =================================================================================== end to end
ROADS = [preset("mild"), preset("malevolent"), ISO8608Road("D", seed=2, length_m=60)]
VEH3 = [VehicleParams(), VehicleParams(sprung_mass_kg=1500.0), VehicleParams(rattle_limit_m=0.05)]


@pytest.mark.parametrize("outer,law", [("backstepping", "arc"), ("backstepping", "ideal"), ("pdc", "backstepping")])
def test_step_batch_reproduces_engine(outer, law):
    ctrl = BacksteppingController(CFG.vehicle, force_limit_n=CAP) if outer == "backstepping" else _pdc(16)
    # the sampled command path, the only one a controller called from Python can have: the engine
    # then runs a PDC inside the compiled loop with the same physics as the stepped driver
    sampled = replace(CFG.actuator, command_path="filtered")
    inner = IdealActuator(CAP, "filtered") if law == "ideal" else HydraulicInnerLoop(sampled, CFG.arc, law)
    ref = simulate(VEH3, ROADS, ctrl, inner, duration_s=1.2)
    out = simulate_stepped(VEH3, ROADS, ctrl, inner, duration_s=1.2, metrics=True)
    got = out["results"]
    assert set(got.signals) == set(ref.signals)
    _assert_signals(got, ref, ref.signals)
    assert (out["fail_step"] == -1).all()
    for i in range(3):  # streamed metrics of the stepped run = metrics of the engine's recording
        want = metrics(ref, i)
        assert list(out["metrics"][i]) == list(want)
        for key, value in want.items():
            assert out["metrics"][i][key] == pytest.approx(value, rel=1e-11, abs=1e-12), key


@pytest.mark.parametrize("law", ["arc", "backstepping"])
def test_run_fused_reproduces_fastpath(law):
    ctrl = _pdc(16)
    inner = HydraulicInnerLoop(CFG.actuator, CFG.arc, law)
    ref = simulate_fast(VEH3, ROADS, ctrl, inner, duration_s=1.5)
    got = simulate_fused(VEH3, ROADS, ctrl, inner, duration_s=1.5, block_steps=200)["results"]
    assert (np.abs(ref["deflection"]) > 0.05).any()  # bump stops in play
    _assert_signals(got, ref, ref.signals)
    ref_m = simulate_fast(VEH3, ROADS, ctrl, inner, duration_s=1.5, record=False)
    got_m = simulate_fused(VEH3, ROADS, ctrl, inner, duration_s=1.5, record=False)
    np.testing.assert_allclose(got_m["x"], ref_m["x"], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(got_m["s"][:, :16], ref_m["s"], rtol=1e-12, atol=1e-9)
    for i in range(3):
        for key, value in ref_m["metrics"][i].items():
            assert got_m["metrics"][i][key] == pytest.approx(value, rel=1e-12, abs=1e-15), key


def test_mixed_batch_equals_separate_runs():
    lag = (replace(CFG.actuator, valve_time_constant_s=2e-3, theta=1.3 * CFG.actuator.theta_nominal), CFG.arc, "arc")
    inners = [(CFG.actuator, CFG.arc, "arc"), (CFG.actuator, CFG.arc, "backstepping"), (CFG.actuator, None, "ideal"),
              lag, (replace(CFG.actuator, theta=0.7 * CFG.actuator.theta_nominal), CFG.arc, "arc")]
    ctrls = [PDCS[5], _pdc(16), None, _pdc(1), PDCS[1]]
    vehicles = [VehicleParams(), VehicleParams(sprung_mass_kg=1500.0), VehicleParams(tyre_liftoff=False),
                VehicleParams(), VehicleParams(sprung_mass_kg=1100.0, bump_stops=False)]
    roads = [preset("malevolent"), ROADS[2], preset("malevolent"), preset("mild"), ROADS[2]]
    kw = dict(duration_s=1.0, block_steps=300)
    batch = simulate_fused(vehicles, roads, ctrls, inners, metrics=True, **kw)
    res = batch["results"]
    for i in range(5):
        one = simulate_fused(vehicles[i], roads[i], ctrls[i], inners[i], metrics=True, **kw)
        for name in one["results"].signals:
            np.testing.assert_array_equal(res[name][:, i], one["results"][name][:, 0], err_msg=name)
        assert batch["metrics"][i] == one["metrics"][0]
    # the combinations the old fast path lacked (valve lag, ideal actuator) against the numpy engine
    for i in (2, 3):
        a, g, law = inners[i]
        inner = IdealActuator(a.force_limit_n) if law == "ideal" else HydraulicInnerLoop(a, g, law)
        ref = simulate(vehicles[i], roads[i], ctrls[i] or "passive", inner, duration_s=1.0)
        for name in ref.signals:
            assert _rel(res[name][:, i], ref[name][:, 0]) < 1e-12, name
        want = metrics(ref, 0)
        for key, value in want.items():
            assert batch["metrics"][i][key] == pytest.approx(value, rel=1e-11, abs=1e-12), key


# =================================================================================== divergence
class NaNAfter(Road):
    """``base`` until ``t_bad``, NaN from then on (a corrupted road record)."""

    def __init__(self, base: Road, t_bad: float) -> None:
        self.base, self.speed_mps, self.x_bad = base, base.speed_mps, base.speed_mps * t_bad

    def profile(self, x):
        left, right = self.base.profile(x)
        bad = np.asarray(x) >= self.x_bad
        return np.where(bad, np.nan, left), np.where(bad, np.nan, right)

    def slope(self, x):
        return self.base.slope(x)


def test_divergence_is_frozen_and_does_not_leak():
    dt = 1e-3
    unstable = PDCController(np.tile(np.r_[np.zeros(7), 4e4, np.zeros(6)], (1, 4, 1)), None, np.inf,
                             rules=np.ones((1, 4)), name="unstable")  # pushes the body along its velocity
    roads = [preset("mild"), NaNAfter(preset("mild"), 0.3 + 0.25 * dt), preset("malevolent"), preset("mild")]
    ctrls = [_pdc(16), _pdc(16), _pdc(16), unstable]
    inners = [(CFG.actuator, CFG.arc, "arc")] * 3 + [(None, None, "ideal")]
    kw = dict(duration_s=1.0, block_steps=250, metrics=True)
    out = simulate_fused(CFG.vehicle, roads, ctrls, inners, **kw)
    res = out["results"]
    # the road turns NaN at t = 0.3 + dt/4: stage 2 of step 300 -> the state at sample 301 is not finite
    assert out["fail_step"][1] == 301 and out["fail_code"][1] == K.FAIL_NONFINITE
    assert out["fail_code"][3] == K.FAIL_BOUND and 0 < out["fail_step"][3] < 1000
    assert (out["fail_step"][[0, 2]] == -1).all()
    healthy = simulate_fused(CFG.vehicle, preset("mild"), _pdc(16), inners[0], **kw)
    for name in res.signals:
        assert np.isnan(res[name][301:, 1]).all()  # nothing recorded once failed
        np.testing.assert_array_equal(res[name][:301, 1], healthy["results"][name][:301, 0], err_msg=name)
        np.testing.assert_array_equal(res[name][:, 0], healthy["results"][name][:, 0], err_msg=name)
    for i in (0, 2):
        one = simulate_fused(CFG.vehicle, roads[i], ctrls[i], inners[i], **kw)
        assert out["metrics"][i] == one["metrics"][0]
    assert np.isfinite(out["x"]).all() and np.isfinite(out["s"]).all()  # frozen at the last good state
    k = out["fail_step"][3]
    assert np.isfinite(res["deflection"][k - 1, 3]).all() and np.isnan(res["deflection"][k, 3]).all()

    class NaNLater:  # a Python controller that breaks for one scenario
        name = "nan-later"

        def __call__(self, obs, car):
            u = PDCS[5](obs, car)
            if obs.t >= 0.2 - 1e-12:
                u[1] = np.nan
            return u

    st_out = simulate_stepped(CFG.vehicle, [preset("mild")] * 2, NaNLater(), inners[0], duration_s=0.4)
    assert st_out["fail_step"].tolist() == [-1, 200] and st_out["fail_code"].tolist() == [0, K.FAIL_NONFINITE]
    sampled = HydraulicInnerLoop(replace(CFG.actuator, command_path="filtered"), CFG.arc)  # as the stepped run
    ref = simulate(CFG.vehicle, preset("mild"), PDCS[5], sampled, duration_s=0.4)
    for name in ref.signals:
        assert _rel(st_out["results"][name][:, 0], ref[name][:, 0]) < 1e-12, name
        assert _rel(st_out["results"][name][:200, 1], ref[name][:200, 0]) < 1e-12, name


# ============================================================================ pure-Python path
_TINY = """
import json, sys
import numpy as np
from suspension import Config, VehicleParams, preset
from suspension import core as K
from suspension.actuators.hydraulic import HydraulicInnerLoop
from suspension.controllers.backstepping import BacksteppingController
from suspension.controllers.pdc import PDCController
from suspension.model.fuzzy import RULES, Membership
from suspension.simulation.run import simulate_fused, simulate_stepped
cfg = Config()
g = np.asarray(json.loads(sys.argv[1]))
pdc = PDCController(g, Membership(0.02, 0.06, "cosine"), cfg.actuator.force_limit_n, rules=RULES)
vs = [VehicleParams(), VehicleParams(sprung_mass_kg=1500.0)]
rs = [preset("malevolent"), preset("mild")]
inners = [HydraulicInnerLoop(cfg.actuator, cfg.arc, "arc"), (cfg.actuator, cfg.arc, "backstepping")]
f = simulate_fused(vs, rs, pdc, inners, duration_s=0.05, metrics=True)
s = simulate_stepped(vs, rs, BacksteppingController(cfg.vehicle, force_limit_n=cfg.actuator.force_limit_n),
                     inners, duration_s=0.05, metrics=True)
out = {"jit": K.plant_rhs.__class__.__name__ != "function"}
for tag, r in (("fused", f), ("stepped", s)):
    out[tag] = {k: v.tolist() for k, v in r["results"].signals.items()}
    out[tag + "_metrics"] = r["metrics"]
print(json.dumps(out))
"""


def test_pure_python_path_gives_the_compiled_numbers(tmp_path):
    gains = _pdc(16).gains
    arg = json.dumps(gains.tolist())
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    runs = {}
    for jit in (False, True):
        proc = subprocess.run([sys.executable, "-c", _TINY, arg], capture_output=True, text=True, timeout=300,
                              env=env if not jit else dict(os.environ), check=True)
        runs[jit] = json.loads(proc.stdout)
        assert runs[jit]["jit"] == jit
    for tag in ("fused", "stepped"):
        for name, v in runs[True][tag].items():
            np.testing.assert_allclose(np.array(runs[False][tag][name]), np.array(v), rtol=1e-12, atol=1e-300,
                                       err_msg=f"{tag} {name}")
        for a, b in zip(runs[False][tag + "_metrics"], runs[True][tag + "_metrics"], strict=True):
            assert a == pytest.approx(b, rel=1e-12, abs=1e-300)


def test_records_refuse_what_they_cannot_hold():
    from suspension.exceptions import ParameterError

    with pytest.raises(ParameterError):
        controller_record([BacksteppingController(CFG.vehicle)])
    with pytest.raises(ParameterError):
        actuator_record([(CFG.actuator, CFG.arc, "magic")])
    with pytest.raises(ValueError):
        metrics_from_signals({"deflection": np.zeros((3, 1, 4)), "mystery": np.zeros((3, 1))}, 1e-3,
                               np.ones(1), np.ones((1, 4)))
    assert K.signal_names(K.LAW_IDEAL)[-6:] == K.BODY_SIGNALS and "spool" not in K.signal_names(K.LAW_IDEAL)
    acc, wk = K.new_accumulators(2, wk_sos(1e-3))
    view = K.accumulator_view(acc, wk)
    assert view.sq_corner.shape == (2, 13, 4) and view.wk_state.shape[:2] == (2, 5) and acc.shape == (2, K.N_ACC)
    view.prev_on[:] = 1.0
    assert (acc[:, K.A_PREV_ON:K.A_PK_DYN] == 1.0).all()  # views, not copies
    view.peak_dyn_tyre[:] = 2.0
    assert (acc[:, K.A_PK_DYN:] == 2.0).all() and (acc[:, K.A_PREV_ON:K.A_PK_DYN] == 1.0).all()
