"""The LMI design: certificate checks on both presets, independent cross-checks, refusals."""

import json
from dataclasses import replace

import numpy as np
import pytest

from shared import design_cache_dir
from suspension.design import certify, hinf_norm, load_design, preset_spec, save_design, synthesize
from suspension.exceptions import DesignError
from suspension.model.fuzzy import RULES, Membership, rule_weights
from suspension.model.params import ActuatorParams, VehicleParams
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


SWEEP = np.logspace(-2, 3, 3000)


def _sweep_norm(A, B, C, w=SWEEP):
    n = A.shape[0]
    return max(np.linalg.norm(C @ np.linalg.solve(1j * x * np.eye(n) - A, B), 2) for x in w)


def test_hinf_norm_against_closed_forms():
    a = 3.0
    assert hinf_norm(np.array([[-a]]), np.array([[1.0]]), np.array([[1.0]])) == pytest.approx(1 / a, rel=1e-5)
    z, wn = 0.1, 5.0  # resonance peak of wn^2/(s^2 + 2 z wn s + wn^2)
    A = np.array([[0, 1], [-wn ** 2, -2 * z * wn]])
    peak = 1 / (2 * z * np.sqrt(1 - z * z))
    assert hinf_norm(A, np.array([[0], [wn ** 2]]), np.array([[1.0, 0]])) == pytest.approx(peak, rel=1e-5)


@pytest.mark.parametrize("which", ["paper_design", "physical_design"])
def test_certificate_passes_on_both_presets(which, request):
    d = request.getfixturevalue(which)
    c = d.certificate
    assert d.status == "optimal"
    assert c["certified"], c["failed"]
    assert c["checks"]["lmis_negative_definite"]["count"] == 192
    assert c["checks"]["lmis_negative_definite"]["figure"] <= -d.spec.margin
    # independent of hinf_norm: a dense frequency sweep of rule 1 stays within gamma/2
    r = d.realization
    K = d.gains[0]
    for i in range(4):
        nrm = _sweep_norm(r.A + r.B_u @ K, r.B_w, r.C_accel[i:i + 1] + r.D_accel[i:i + 1] @ K)
        assert nrm <= d.gamma / 2 * (1 + 1e-6)


def test_paper_gamma_and_what_table3_claims(paper_design):
    # Table 3 gives gamma^2 = 333; the same order, not the same number (NOTES.md: ~550).
    assert 300 < paper_design.gamma ** 2 < 1000
    assert paper_design.gamma_joint == pytest.approx(paper_design.gamma, rel=1e-4)


def test_physical_rho_composes_the_guarantee(physical_design):
    d = physical_design
    spec = d.spec
    # rho = gamma^2/4 * road energy (eq. 38), and the rattle bound holds on that ellipsoid
    assert d.rho >= d.gamma ** 2 / 4 * spec.road_energy * (1 - 1e-9)
    phi = d.realization.C_deflection
    Q = np.linalg.inv(d.lyapunov)
    bound = np.sqrt(d.rho * np.einsum("ij,jk,ik->i", phi, Q, phi))
    assert np.all(bound <= spec.delta_m)


def test_random_blends_stable_with_another_seed(paper_design):
    r = paper_design.realization
    rng = np.random.default_rng(99)
    for _ in range(100):
        w = rng.dirichlet(np.ones(16) * 0.2)
        K = np.tensordot(w, paper_design.gains, axes=1)
        assert np.linalg.eigvals(r.A + r.B_u @ K).real.max() < 0


def test_certificate_can_fail(paper_design):
    bad = replace(paper_design, gains=paper_design.gains * 3.0)
    c = certify(bad)
    assert not c["certified"] and "lmis_negative_definite" in c["failed"]


def test_corner_form_is_refused_not_solved():
    with pytest.raises(DesignError, match="not stabilizable"):
        synthesize(realization=FullCar().corner)


@pytest.mark.slow  # the diagnosis solves a sequence of relaxed problems (a minute or more)
def test_infeasible_force_bound_is_diagnosed_paper_preset():
    spec = replace(preset_spec("paper"), sigma_n=0.02)  # Table 3's rho makes even 1 N feasible
    with pytest.raises(DesignError) as e:
        synthesize(spec=spec)
    msg = str(e.value)
    assert "force bound (28)" in msg and "smallest feasible sigma" in msg


@pytest.mark.slow
def test_infeasible_force_limit_is_diagnosed():
    vehicle = VehicleParams()
    act = ActuatorParams(supply_pressure_pa=775.0, allow_implausible=True)  # force limit ~1 N
    spec = preset_spec("physical", vehicle, act.force_limit_n)
    with pytest.raises(DesignError) as e:
        synthesize(vehicle, spec)
    msg = str(e.value)
    assert "Diagnosis" in msg and "force bound (28)" in msg and "smallest feasible sigma" in msg


def test_rule_weights_nonnegative_and_sum_to_one(rng):
    m = Membership(0.02, 0.06)
    h = rng.uniform(-0.12, 0.12, size=(2000, 4))
    w = rule_weights(h, m)
    assert np.all(w >= 0) and np.allclose(w.sum(axis=1), 1.0)
    # small deflections weight rule 1 (all acceleration), large ones rule 13 (all deflection)
    assert rule_weights(np.zeros(4), m)[0] == pytest.approx(1.0)
    assert rule_weights(np.full(4, 0.07), m)[12] == pytest.approx(1.0)
    assert RULES.shape == (16, 4) and len({tuple(r) for r in RULES}) == 16


def test_design_file_round_trip_and_refusals(paper_design, tmp_path):
    p = tmp_path / "d.json"
    save_design(paper_design, p)
    data = load_design(p)
    assert data.gains.shape == (16, 4, 18) and data.status == "optimal"
    fields = data.to_json()  # the loaded Design holds what the file holds
    for key in ("states", "A", "B_u", "B_w", "C_accel", "D_accel", "rules", "gamma", "lyapunov",
                "solver", "solve_time_s", "certificate", "preset"):
        assert key in fields
    raw = json.loads(p.read_text())
    raw["certificate"]["certified"] = False  # the recomputed verdict counts; a file contradicting it is refused
    raw["certificate"]["failed"] = ["hinf_within_bound"]
    p.write_text(json.dumps(raw))
    with pytest.raises(DesignError, match="contradicts itself"):
        load_design(p)
    p.write_text("{not json")
    with pytest.raises(DesignError, match="not valid JSON"):
        load_design(p)
