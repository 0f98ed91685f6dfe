"""Issue 11, design side: the pole region of the LMI design and the cascade certificate."""

from dataclasses import replace

import numpy as np
import pytest

from shared import design_cache_dir
from suspension.actuators.records import actuator_record
from suspension.core import O_DEFL_RATE, O_RELACC, actuator_rhs_batch, actuator_rhs_command_batch, plant_rhs_batch
from suspension.design import certify, load_design, preset_spec, save_design, synthesize
from suspension.design.cascade import cascade_check, cascade_matrices, inner_bandwidth_radps, inner_loop_model
from suspension.design.spec import CASCADE_SEPARATION, HinfSpec, pole_limit_radps
from suspension.exceptions import NotCertifiedError, ParameterError
from suspension.model.batch import CarBatch
from suspension.model.params import ActuatorParams, ArcParams, VehicleParams
from suspension.model.plant import FullCar


def _shared_design(tmp_path_factory, preset: str):
    # the preset's design as every other test module builds it, through the design cache they share:
    # each preset is solved once per test session
    from suspension import Config
    from suspension.design import DesignCache
    from suspension.registry import design_for

    return design_for("fuzzy-hinf", Config(), preset=preset,
                      cache=DesignCache(design_cache_dir(tmp_path_factory)))


@pytest.fixture(scope="module")
def paper_design(tmp_path_factory):
    return _shared_design(tmp_path_factory, "paper")


@pytest.fixture(scope="module")
def physical_design(tmp_path_factory):
    return _shared_design(tmp_path_factory, "physical")


# --------------------------------------------------------------------------- the linearization
def _nonlinear_rhs(z, K, act, arc, lag):
    """The compiled kernels' right-hand side of plant + inner loop, with u_des = K x (zero road);
    on the continuous path the law tracks F_d = K x with F_d' = K x' (the kernels' stage)."""
    continuous = act.command_path == "continuous"
    m = 4 if continuous else 12  # inner states per block of corners carried: F_a | F_a, F_c, F_c'
    x = z[:14]
    s = np.zeros(20)
    s[:m] = z[14:14 + m]
    s[12:16] = 1.0  # theta_hat = theta_nominal
    if lag:
        s[16:20] = z[14 + m:18 + m]
    car = CarBatch(VehicleParams()).record
    rec = actuator_record([(act, arc, "arc")])
    dx, out = plant_rhs_batch(x[None], s[None, 0:4].copy(), np.zeros((1, 4)), car)
    v, a = out[:, O_DEFL_RATE].copy(), out[:, O_RELACC].copy()
    if continuous:
        ds, _ = actuator_rhs_command_batch(s[None], (K @ x)[None], (K @ dx[0])[None], v, a, rec)
    else:
        ds, _, _ = actuator_rhs_batch(s[None], (K @ x)[None], v, a, rec)
    keep = list(range(m)) + (list(range(16, 20)) if lag else [])
    return np.r_[dx[0], ds[0, keep]]


@pytest.mark.parametrize("path", ["continuous", "filtered"])
@pytest.mark.parametrize("lag", [0.0, 2.2e-3])
def test_linearization_matches_the_kernels_jacobian(lag, path):
    # theta off its nominal value and k_f != 0, so every term of the hand derivation is exercised
    act = ActuatorParams(theta=4.2e11, kf=50.0, valve_time_constant_s=lag, command_path=path)
    arc = ArcParams()
    rng = np.random.default_rng(1)
    K = rng.normal(0, 2e3, (4, 14))
    M = cascade_matrices(FullCar().minimal, K, act, arc, lag)[0]
    n = M.shape[0]
    # a small state around zero load: forces of mN, so that Lemma 3's robust term (cubic in the
    # state, left out of the linearization) stays below the tolerance
    scale = np.r_[np.full(14, 1e-6), np.full(4 if path == "continuous" else 12, 1e-3), np.full(4 if lag else 0, 1e-11)]
    z0 = rng.normal(0, 1, n) * scale
    J = np.empty((n, n))
    for k in range(n):
        h = 1e-3 * scale[k]
        e = np.zeros(n)
        e[k] = h
        J[:, k] = (_nonlinear_rhs(z0 + e, K, act, arc, lag) - _nonlinear_rhs(z0 - e, K, act, arc, lag)) / (2 * h)
    for i in range(n):  # row by row: the rows' units differ by orders of magnitude
        assert np.abs(J[i] - M[i]).max() <= 1e-6 * np.abs(M[i]).max() + 1e-12, f"row {i}"


def test_force_error_decays_at_c1_and_the_bandwidth_is_the_filters():
    A, *_ = inner_loop_model(ActuatorParams(), ArcParams(c1=70.0))
    assert A[0, 0] == pytest.approx(-70.0)
    for hz in (5.0, 50.0, 120.0):  # a 2nd-order Butterworth is 3 dB down at its natural frequency
        sampled = ActuatorParams(command_filter_hz=hz, command_path="filtered")
        assert inner_bandwidth_radps(sampled, ArcParams()) == pytest.approx(2 * np.pi * hz, rel=1e-6)
    # the continuous path without a lag: F_a = F_d exactly, whatever the frequency
    assert inner_bandwidth_radps(ActuatorParams(), ArcParams()) == np.inf


def test_bandwidth_with_the_lag_against_the_closed_form():
    # blocked piston, nominal theta: F_a / F_c = (s + c1) / (tau s^2 + s + c1) (derived by hand),
    # in series with the Butterworth filter
    tau, c1, wc = 2.2e-3, 100.0, 2 * np.pi * 50
    act = ActuatorParams(datasheet_valve_time_constant_s=tau, command_path="filtered")
    bw = inner_bandwidth_radps(act, ArcParams(c1=c1), tau)

    def g(w):
        s = 1j * w
        return abs((s + c1) / (tau * s * s + s + c1) * wc ** 2 / (s * s + np.sqrt(2) * wc * s + wc ** 2))

    assert g(bw) == pytest.approx(1 / np.sqrt(2), rel=1e-6)
    assert all(g(w) > 1 / np.sqrt(2) for w in np.linspace(1, 0.999 * bw, 400))


# --------------------------------------------------------------------------- the certificate
@pytest.mark.parametrize("which", ["paper_design", "physical_design"])
def test_shipped_presets_pass_the_cascade_certificate(which, request):
    d = request.getfixturevalue(which)
    c = d.certificate
    assert c["certified"], c["failed"]
    for key in ("cascade_stable", "cascade_stable_valve_lag"):
        assert c["checks"][key]["passed"]
    cas = c["cascade"]
    # the continuous command path: F_a = F_d exactly without a lag; the datasheet lag bounds it
    assert cas["inner_bandwidth_hz"] is None
    lag = ActuatorParams().datasheet_valve_time_constant_s
    assert cas["inner_bandwidth_valve_lag_hz"] == pytest.approx(
        inner_bandwidth_radps(ActuatorParams(), ArcParams(), lag) / (2 * np.pi))
    assert cas["valve_lag_s"] == ActuatorParams().datasheet_valve_time_constant_s
    # recomputed here from the eigenvalues of each rule's cascade, independently of the margin logic
    act, arc = d.spec.actuator, d.spec.arc
    worst = max(np.linalg.eigvals(M).real.max()
                for M in cascade_matrices(FullCar().minimal, d.gains[:, :, :14], act, arc))
    outer = max(np.linalg.eigvals(FullCar().minimal.A + FullCar().minimal.B_u @ K[:, :14]).real.max() for K in d.gains)
    assert worst < 0.5 * outer < 0


def test_cascade_refuses_the_paper_design_behind_a_2hz_filter(paper_design, tmp_path):
    slow = replace(paper_design.spec, actuator=ActuatorParams(command_filter_hz=2.0, command_path="filtered"))
    too_fast = replace(paper_design, spec=slow, certificate={})
    c = certify(too_fast)
    assert not c["certified"]
    assert "cascade_stable" in c["failed"] and "cascade_stable_valve_lag" in c["failed"]
    assert c["cascade"]["max_real_per_s"] > 0  # unstable, not merely slow
    msg = c["checks"]["cascade_stable"]["where"]
    assert "22.8 Hz" in msg and "2 Hz command filter" in msg and "too fast for the inner loop" in msg
    # and a file of it is refused like any uncertified design
    save_design(replace(too_fast, certificate=c), tmp_path / "d.json")
    with pytest.raises(NotCertifiedError, match="cascade_stable"):
        load_design(tmp_path / "d.json")


@pytest.mark.slow  # a 16-rule solve (a minute or two)
def test_physical_without_its_pole_region_is_refused(physical_design):
    # the case: the stiff design without the region behind the sampled path's 50 Hz filter
    # (a ~17 Hz limit cycle in simulation)
    sampled = ActuatorParams(command_path="filtered")
    d = synthesize(spec=replace(physical_design.spec, max_pole_radps=None, actuator=sampled))
    c = d.certificate
    assert not c["certified"] and "cascade_stable" in c["failed"]
    w = c["checks"]["cascade_stable"]
    # unstable, oscillating below the 50 Hz filter (the outer loop's 27 Hz pole pulled into the right half plane)
    hz = float(w["where"].split(" at ")[1].split(" Hz")[0])
    assert w["figure"] > 0 and 0 < hz < 50
    assert "poles_in_region" not in c["checks"]
    assert c["cascade"]["outer_fastest_pole_hz"] > pole_limit_radps(sampled, ArcParams()) / (2 * np.pi)


def test_pole_region_holds_for_rules_and_blends(physical_design):
    d = physical_design
    r = d.realization
    limit = d.spec.max_pole_radps
    assert limit == pytest.approx(pole_limit_radps(ActuatorParams(), ArcParams()))
    assert limit == pytest.approx(inner_bandwidth_radps(ActuatorParams(), ArcParams(), 2.2e-3) / CASCADE_SEPARATION)
    w = np.random.default_rng(5).dirichlet(np.full(16, 0.3), size=100)
    K = np.concatenate([d.gains, np.tensordot(w, d.gains, axes=1)])
    assert np.abs(np.linalg.eigvals(r.A + r.B_u @ K)).max() < limit
    assert d.certificate["checks"]["poles_in_region"]["passed"]
    region = d.certificate["checks"]["region_lmis_negative_definite"]
    assert region["count"] == 16 and region["figure"] <= -d.spec.margin


def test_cascade_check_on_the_passive_car_and_a_stiff_gain():
    m = FullCar().minimal
    ok = cascade_check(m, np.zeros((1, 4, 14)), ActuatorParams(), ArcParams())
    assert all(c["passed"] for c in ok["cases"].values())
    # a huge skyhook-like gain on the body velocities: fast outer poles, the filter cannot follow
    K = np.zeros((4, 14))
    K[:, 7:10] = -3e5 * FullCar().T
    sampled = ActuatorParams(command_path="filtered")
    bad = cascade_check(m, K[None], sampled, ArcParams(), ["skyhook"])
    assert not bad["cases"]["no_lag"]["passed"] and "skyhook" in bad["cases"]["no_lag"]["message"]
    # on the continuous path ARC's exact compensation holds without a lag (Z' = -c1 Z whatever the
    # outer gain), and the datasheet valve lag is what the stiff gain cannot live with
    cont = cascade_check(m, K[None], ActuatorParams(), ArcParams(), ["skyhook"])
    assert cont["cases"]["no_lag"]["passed"] and not cont["cases"]["valve_lag"]["passed"]
    assert "servo-valve lag 2.2 ms" in cont["cases"]["valve_lag"]["message"]
    assert cont["cases"]["valve_lag"]["max_real_per_s"] > 0


# --------------------------------------------------------------------------- spec and file
@pytest.mark.parametrize("kw, text", [
    ({"max_pole_radps": 0.0}, "design.max_pole_radps = 0.0: must be null"),
    ({"max_pole_radps": float("nan")}, "design.max_pole_radps = nan"),
    ({"max_pole_radps": True}, "design.max_pole_radps = True"),
    ({"actuator": ActuatorParams()}, "design.arc = None: must be given together with design.actuator"),
    ({"actuator": {"q2": 1.0}, "arc": ArcParams()}, "design.actuator = {'q2': 1.0}: must be null or an ActuatorParams"),
])
def test_spec_refuses_bad_region_and_inner_loop(kw, text):
    with pytest.raises(ParameterError, match=text.replace("(", r"\(").replace("{", r"\{")):
        HinfSpec(**kw)


def test_spec_from_dict_names_the_inner_loop_field():
    d = preset_spec("physical").to_dict()
    assert d["max_pole_radps"] == pytest.approx(pole_limit_radps(ActuatorParams(), ArcParams()))
    assert HinfSpec.from_dict(d) == preset_spec("physical")
    d["actuator"]["q2"] = -1.0
    with pytest.raises(ParameterError, match=r"preset\.actuator\.q2 = -1\.0: must be > 0"):
        HinfSpec.from_dict(d)


def test_design_file_records_region_and_inner_loop(physical_design, tmp_path):
    save_design(physical_design, tmp_path / "p.json")
    back = load_design(tmp_path / "p.json")
    assert back.spec == physical_design.spec and back.spec.max_pole_radps is not None
    assert back.certificate["cascade"] == pytest.approx(physical_design.certificate["cascade"])


def test_design_file_region_field_is_checked(physical_design, tmp_path):
    import json

    from suspension.exceptions import DesignFileError

    save_design(physical_design, tmp_path / "p.json")
    data = json.loads((tmp_path / "p.json").read_text())
    data["preset"]["max_pole_radps"] = -1.0
    (tmp_path / "bad.json").write_text(json.dumps(data))
    with pytest.raises(DesignFileError, match=r"preset\.max_pole_radps = -1\.0: must be null"):
        load_design(tmp_path / "bad.json")
    # a region tighter than the gains' fastest pole (10 rad/s) is caught by the re-run certificate
    data["preset"]["max_pole_radps"] = 10.0
    (tmp_path / "tight.json").write_text(json.dumps(data))
    with pytest.raises(NotCertifiedError, match="poles_in_region"):
        load_design(tmp_path / "tight.json")
    del data["preset"]["actuator"]
    (tmp_path / "old.json").write_text(json.dumps(data))
    with pytest.raises(DesignFileError, match=r"preset\.actuator: missing"):
        load_design(tmp_path / "old.json")


def test_every_preset_records_a_pole_region_from_the_actuator(paper_design):
    # paper: the region is certified, not imposed (Table 3's design as it is); physical imposes it
    limit = pole_limit_radps(ActuatorParams(), ArcParams())
    spec = preset_spec("paper")
    assert spec.max_pole_radps == pytest.approx(limit) and spec.impose_pole_region is False
    assert preset_spec("physical").impose_pole_region is True
    checks = paper_design.certificate["checks"]
    assert checks["poles_in_region"]["passed"] and "region_lmis_negative_definite" not in checks
    outer = FullCar().minimal
    fastest = max(np.abs(np.linalg.eigvals(outer.A + outer.B_u @ K[:, :14])).max() for K in paper_design.gains)
    assert fastest == pytest.approx(checks["poles_in_region"]["figure"], rel=1e-6) or fastest < limit
    # a slower actuator shrinks the region below the paper design's fastest pole: refused
    slow_valve = ActuatorParams(datasheet_valve_time_constant_s=0.05)
    tight = replace(paper_design.spec, actuator=slow_valve, max_pole_radps=pole_limit_radps(slow_valve, ArcParams()))
    c = certify(replace(paper_design, spec=tight, certificate={}))
    assert not c["certified"] and "poles_in_region" in c["failed"]
