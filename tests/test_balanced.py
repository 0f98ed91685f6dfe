"""Issue 18: the default design (the balanced preset) is derived from the car and the actuator,
certified for any plausible car (a symmetric track among them), and its rules are the two
H2 gains the certificate says they are."""

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from shared import design_cache_dir
from suspension import Config
from suspension.design import DesignCache, preset_spec
from suspension.design.certificate import iso_road_ratios
from suspension.design.h2 import DESIGN_SPEEDS_MPS
from suspension.design.presets import DEFAULT_PRESET
from suspension.design.spec import BALANCED_MEMBERSHIP
from suspension.model.fuzzy import RULES
from suspension.model.params import ActuatorParams, VehicleParams, load_config
from suspension.registry import design_for

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable


@pytest.fixture(scope="module")
def default_design(tmp_path_factory):
    return design_for("fuzzy-hinf", Config(), cache=DesignCache(design_cache_dir(tmp_path_factory)))


def test_the_default_is_the_balanced_preset_and_certified(default_design):
    assert DEFAULT_PRESET == "balanced"
    d = default_design
    assert d.spec.name == "balanced" and d.spec.rule_form == "whole-car" and d.spec.comfort_synthesis == "h2"
    assert d.certified, d.certificate["failed"]
    checks = d.certificate["checks"]
    for name in ("h2_bounds_met", "no_road_feedback", "cascade_stable_valve_lag", "comfort_rule_within_own_bound",
                 "lmis_negative_definite", "random_blends_stable"):
        assert checks[name]["passed"], name
    assert d.certificate["blend"]["covered"] is True


def test_rule_1_is_the_comfort_gain_and_every_other_rule_the_clearance_gain(default_design):
    g = default_design.gains
    assert np.all(RULES[0] == 1)
    for j in range(1, 16):
        np.testing.assert_array_equal(g[j], g[1])
    assert not np.allclose(g[0], g[1])
    assert not g[:, :, 14:].any()  # no gain on the road height
    # the clearance gain holds the travel tighter than the comfort gain, as its bound says
    v = default_design.vehicle
    comfort, clearance = (iso_road_ratios(v, g[k], 20.0, points=8000) for k in (0, 1))
    assert clearance["travel"].max() <= default_design.spec.clearance_travel_ratio * (1 + 3e-3)
    assert clearance["travel"].max() < comfort["travel"].max()


def test_the_spec_is_derived_from_the_car_and_the_actuator():
    car = VehicleParams(rattle_limit_m=0.1)
    act = ActuatorParams(supply_pressure_pa=9.0e6)
    spec = preset_spec("balanced", car, act.force_limit_n, actuator=act)
    assert spec.delta_m == 0.1
    assert (spec.membership.low_m, spec.membership.high_m) == pytest.approx(tuple(0.1 * x for x in BALANCED_MEMBERSHIP))
    assert spec.sigma_n == pytest.approx(act.force_limit_n / spec.epsilon)
    assert spec.actuator == act
    base = preset_spec("balanced")
    assert base.delta_m == VehicleParams().rattle_limit_m and base.sigma_n != spec.sigma_n


@pytest.mark.slow
def test_an_impossible_bound_is_refused_naming_it_and_what_helps(tmp_path_factory):
    from suspension.design.solve import synthesize
    from suspension.exceptions import DesignError

    spec = replace(preset_spec("balanced"), tyre_load_ratio=0.3, travel_ratio=0.3)
    with pytest.raises(DesignError, match=r"comfort rule: no gain met RMS tyre load <= 0.3 .*a larger"
                                          r" design.tyre_load_ratio or design.travel_ratio"):
        synthesize(VehicleParams(), spec)
    # the change it names helps: larger bounds (the preset's own) certify
    helped = replace(spec, tyre_load_ratio=1.0, travel_ratio=1.0)
    d = DesignCache(design_cache_dir(tmp_path_factory)).get_or_solve(VehicleParams(), helped)
    assert d.certified


CARS = {
    "compact": ROOT / "examples" / "compact-car.toml",
    "suv": ROOT / "examples" / "suv.toml",
    "heavy": ROOT / "examples" / "heavy-car.toml",
    "van": {"vehicle": {"sprung_mass_kg": 2900.0, "pitch_inertia_kgm2": 5500.0, "roll_inertia_kgm2": 1500.0,
                        "a_m": 1.6, "b_m": 1.9, "c_m": 0.85, "d_m": 0.85, "spring_front_npm": 40000.0,
                        "spring_rear_npm": 40000.0, "damper_front_nspm": 3500.0, "damper_rear_nspm": 4000.0,
                        "unsprung_front_kg": 80.0, "unsprung_rear_kg": 90.0, "tyre_front_npm": 300000.0,
                        "tyre_rear_npm": 300000.0, "rattle_limit_m": 0.12}},
    "symmetric-0.75": {"vehicle": {"c_m": 0.75, "d_m": 0.75}},  # 0.70 and 0.70/0.71: the centimetre test
}


def _config_file(name, tmp_path) -> Path:
    src = CARS[name]
    if isinstance(src, Path):
        return src
    path = tmp_path / f"{name}.toml"
    path.write_text("\n".join(f"[{sec}]\n" + "\n".join(f"{k} = {v!r}" for k, v in body.items())
                              for sec, body in src.items()) + "\n")
    return path


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(CARS))
def test_design_certifies_the_default_preset_for_any_car(name, tmp_path):
    """`suspension design --config CAR` certifies the default preset for every car of the family,
    a symmetric track among them; the comfort gain keeps the car's own road holding and travel.
    Solved in the run's design cache (no design ships for these cars), so a car another test designs
    too (the README's compact car) is solved once in the run and re-certified when the other loads it."""
    cfg_path = _config_file(name, tmp_path)
    out = tmp_path / "design.json"
    proc = subprocess.run([PY, "-m", "suspension.cli", "design", "--config", str(cfg_path), "--out", str(out)],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert "certified: yes" in proc.stdout
    data = json.loads(out.read_text())
    assert data["preset"]["name"] == "balanced" and data["certificate"]["certified"] is True
    vehicle = load_config(cfg_path).vehicle
    gains = np.array(data["gains"])
    for speed in DESIGN_SPEEDS_MPS:
        r = iso_road_ratios(vehicle, gains[0], speed, points=8000)
        assert r["tyre"].max() <= 1.0 + 3e-3 and r["travel"].max() <= 1.0 + 3e-3


@pytest.mark.slow
def test_a_centimetre_of_track_does_not_change_the_design():
    """c = d = 0.70 m (exactly symmetric) and c = 0.70, d = 0.71 m give designs a centimetre apart."""
    from suspension.design.solve import synthesize

    a = synthesize(VehicleParams(c_m=0.7, d_m=0.7), preset_spec("balanced", VehicleParams(c_m=0.7, d_m=0.7)))
    b = synthesize(VehicleParams(c_m=0.7, d_m=0.71), preset_spec("balanced", VehicleParams(c_m=0.7, d_m=0.71)))
    assert a.certified and b.certified
    # the symmetric car's gains are their own mirror image (roll negated, left and right swapped)
    Mx = np.zeros((14, 14))
    for i, j, sgn in ((0, 0, 1), (1, 1, 1), (2, 2, -1), (3, 4, 1), (4, 3, 1), (5, 6, 1), (6, 5, 1)):
        Mx[i, j] = Mx[i + 7, j + 7] = sgn
    Mu = np.array([[0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 1], [0, 0, 1, 0]], dtype=float)
    for K in (a.gains[0][:, :14], a.gains[1][:, :14]):
        np.testing.assert_allclose(Mu @ K @ Mx, K, rtol=0, atol=1e-9 * np.abs(K).max())
    wa = np.array(a.synthesis["comfort"]["ratios"]["wk"])
    wb = np.array(b.synthesis["comfort"]["ratios"]["wk"])
    assert np.abs(wa - wb).max() < 0.02


@pytest.mark.parametrize("status, needle", [
    ("solver_error (Solver 'CLARABEL' failed)", "the SDP solver failed on the certificate of the blend of the comfort"
                                                " and clearance gains .*a solver failure, not infeasibility"),
    ("infeasible", "no single Lyapunov matrix certifies the blend .*a larger design.clearance_travel_ratio"),
])
def test_a_solver_failure_is_reported_as_one_not_as_infeasibility(status, needle, default_design, monkeypatch):
    from suspension.design import solve
    from suspension.exceptions import DesignError

    # the gains as the synthesis made them (the shipped design's), the certificate's SDP stopped
    monkeypatch.setattr(solve, "h2_gains", lambda *a, **k: (default_design.gains, {"cpu_s": 0.0, "record": {}}))
    monkeypatch.setattr(solve, "blend_lyapunov_polytopic", lambda *a, **k: (None, status, 0.0))
    with pytest.raises(DesignError, match=needle):
        solve.synthesize(VehicleParams(), preset_spec("balanced"))


def test_a_symmetric_car_is_found_symmetric_and_its_gains_projected():
    from suspension.design.h2 import _mirror_projection
    from suspension.model.plant import FullCar

    rng = np.random.default_rng(0)
    K = rng.standard_normal((4, 14))
    m = FullCar(VehicleParams()).minimal  # Table 2: c = 0.7, d = 0.8 m, not its own mirror image
    assert np.array_equal(_mirror_projection(m.A, m.B_u)(K), K)
    m = FullCar(VehicleParams(c_m=0.75, d_m=0.75)).minimal
    P = _mirror_projection(m.A, m.B_u)
    Ks = P(K)
    np.testing.assert_allclose(P(Ks), Ks, atol=1e-15)  # a projection
    # on the symmetric car a heave start excites no roll under the projected gain, and does under the raw one
    from scipy.linalg import expm

    for gain, rolls in ((Ks, False), (K, True)):
        x = expm((m.A + m.B_u @ (100.0 * gain)) * 0.2) @ np.eye(14)[:, 0]
        assert bool(abs(x[2]) > 1e-6 * np.abs(x).max()) == rolls
