"""Issue 12 (the default before the balanced preset of issue 18): the clearance design's rules
differ, its certificate covers the blend as it occurs, and it is comfortable on the mild bump and
clear of the stops on the malevolent one through the ARC loop."""

from dataclasses import replace

import numpy as np
import pytest

from shared import design_cache_dir
from suspension import Config
from suspension.design import DesignCache, load_design, preset_spec, save_design
from suspension.design.spec import CLEARANCE_STRUT_FACTOR, HinfSpec
from suspension.exceptions import ParameterError
from suspension.model.fuzzy import RULES
from suspension.model.params import CORNERS
from suspension.model.plant import FullCar
from suspension.model.road import preset
from suspension.registry import controller_from_design, design_for, make_inner
from suspension.simulation.engine import simulate
from suspension.simulation.metrics import metrics


def _cache(tmp_path_factory):
    return DesignCache(design_cache_dir(tmp_path_factory))  # shared with the other modules


@pytest.fixture(scope="module")
def default_design(tmp_path_factory):
    return design_for("fuzzy-hinf", Config(), preset="clearance", cache=_cache(tmp_path_factory))


@pytest.fixture(scope="module")
def comfort_design(tmp_path_factory):
    return design_for("hinf", Config(), preset="paper", cache=_cache(tmp_path_factory))


def test_the_clearance_preset_is_two_gain_and_certified(default_design):
    assert default_design.spec.name == "clearance" and default_design.spec.rule_form == "two-gain"
    assert default_design.certified, default_design.certificate["failed"]
    assert default_design.certificate["blend"]["covered"] is True


def test_rules_differ_comfort_is_table3s_single_rule_and_clearance_adds_a_strut(default_design, comfort_design):
    g = default_design.gains
    comfort, clearance = g[0], g[12]  # rule 1: every corner weights acceleration; rule 13: none does
    assert np.all(RULES[0] == 1) and np.all(RULES[12] == 0)
    # the comfort gain is the single-rule paper design's gain (the same LMIs, solved alike)
    np.testing.assert_allclose(comfort, comfort_design.gains[0], rtol=1e-9, atol=1e-6)
    # every rule takes corner i's row from one of the two gains, by its premise
    for j, lam in enumerate(RULES):
        for i in range(4):
            np.testing.assert_array_equal(g[j, i], comfort[i] if lam[i] == 1 else clearance[i])
    # the difference is a strut spring and damper: -k d_i - c d_i', d from the car's geometry
    spec = default_design.spec
    m = FullCar(default_design.vehicle).minimal
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.normal(size=14) * 0.01, np.zeros(4)])
    d = m.C_deflection @ x[:14]
    d_rate = m.C_deflection[:, :7] @ x[7:14]  # positions 0..6, their rates 7..13
    want = -(spec.clearance_stiffness_n_per_m * d + spec.clearance_damping_ns_per_m * d_rate)
    np.testing.assert_allclose((clearance - comfort) @ x, want, rtol=1e-9, atol=1e-9)
    assert spec.clearance_stiffness_n_per_m == CLEARANCE_STRUT_FACTOR * 16000.0


def test_one_lyapunov_matrix_decreases_along_every_vertex_and_blend(default_design, rng):
    # independent of the certificate: the plant from FullCar, P from the design file, plain eigenvalues
    r = FullCar(default_design.vehicle).design(default_design.spec.road_filter_rad_s)
    P = default_design.lyapunov
    assert np.linalg.eigvalsh(P).min() > 0
    worst = -np.inf
    for K in default_design.gains:
        Acl = r.A + r.B_u @ K
        worst = max(worst, np.linalg.eigvalsh(Acl.T @ P + P @ Acl).max())
    assert worst < 0
    # a membership changing at any rate stays in the convex hull: random blends, the same P
    for w in rng.dirichlet(np.full(16, 0.3), size=50):
        Acl = r.A + r.B_u @ np.tensordot(w, default_design.gains, axes=1)
        assert np.linalg.eigvalsh(Acl.T @ P + P @ Acl).max() < 0


def test_the_strut_factor_is_the_largest_that_keeps_the_poles_in_the_region(default_design):
    # the stated reason for CLEARANCE_STRUT_FACTOR: of 1, 2, 4, 8 the largest whose every vertex pole is
    # within 3/4 of the pole region
    spec, r = default_design.spec, default_design.realization
    comfort = default_design.gains[0]
    strut = (default_design.gains[12] - comfort) / CLEARANCE_STRUT_FACTOR

    def fastest(f):
        ks = [np.where(lam[:, None] == 1, comfort, comfort + f * strut) for lam in RULES]
        return max(np.abs(np.linalg.eigvals(r.A + r.B_u @ K)).max() for K in ks)

    limit = 0.75 * spec.max_pole_radps
    assert fastest(CLEARANCE_STRUT_FACTOR) < limit < fastest(2 * CLEARANCE_STRUT_FACTOR)


def test_comfort_on_mild_and_clearance_on_malevolent_through_arc(default_design):
    cfg = Config()
    ctrl = controller_from_design(cfg, default_design)
    out = {}
    for road in ("mild", "malevolent"):
        res = simulate(cfg.vehicle, preset(road), ctrl, make_inner("arc", cfg), duration_s=3.0)
        res.check()
        out[road] = (metrics(res), res)
    mild, malevolent = out["mild"][0], out["malevolent"][0]
    assert mild["rms_body_accel_FR"] <= 0.10  # passive: 0.494
    assert malevolent["bumpstop_contacts_total"] == 0
    assert max(malevolent[f"peak_deflection_ratio_{c}"] for c in CORNERS) <= 0.95
    # on the mild bump every corner stays in its comfort region, where the comfort rule's bound holds
    defl = out["mild"][1]["deflection"]
    assert np.abs(defl).max() < default_design.spec.membership.low_m


def test_design_file_round_trip_keeps_the_form(default_design, tmp_path):
    path = tmp_path / "d.json"
    save_design(default_design, path)
    back = load_design(path, default_design.vehicle)
    assert back.certified and back.spec == default_design.spec
    np.testing.assert_array_equal(back.gains, default_design.gains)


@pytest.mark.parametrize("kw, text", [
    ({"rule_form": "both"}, "design.rule_form = 'both': must be one of per-rule, two-gain"),
    ({"rule_form": "two-gain", "common_lyapunov": False}, "design.common_lyapunov = false"),
    ({"rule_form": "two-gain", "rho": None, "road_energy": 1.0}, "design.rho = None"),
    ({"clearance_stiffness_n_per_m": -1.0}, "design.clearance_stiffness_n_per_m = -1.0"),
    ({"clearance_damping_ns_per_m": float("nan")}, "design.clearance_damping_ns_per_m"),
])
def test_spec_refuses_a_bad_two_gain_form(kw, text):
    with pytest.raises(ParameterError, match=text.replace("(", r"\(").replace(")", r"\)")):
        HinfSpec(**kw)


def test_an_older_design_file_without_the_form_reads_as_per_rule():
    d = preset_spec("paper").to_dict()
    for k in ("rule_form", "clearance_stiffness_n_per_m", "clearance_damping_ns_per_m"):
        del d[k]
    assert HinfSpec.from_dict(d) == preset_spec("paper")
    assert replace(preset_spec("clearance"), name="x").rule_form == "two-gain"


@pytest.mark.slow
def test_the_papers_per_rule_form_is_not_certified_as_a_blend(tmp_path_factory):
    # the paper's own form (one Q per rule): a blend of its rules is unstable; the cache hands it out only
    # when asked for an uncertified design (the report's trade-off), the registry never
    from suspension.exceptions import NotCertifiedError
    from suspension.registry import check_design_for

    cache = _cache(tmp_path_factory)
    spec = replace(preset_spec("paper"), common_lyapunov=False)
    d = cache.get_or_solve(Config().vehicle, spec, uncertified_ok=True)
    assert not d.certified and "random_blends_stable" in d.certificate["failed"]
    assert d.certificate["blend"]["covered"] is False
    with pytest.raises(NotCertifiedError):
        cache.get_or_solve(Config().vehicle, spec)
    with pytest.raises(NotCertifiedError):
        check_design_for("fuzzy-hinf", Config(), d)
    # the blend really is unstable: a random convex blend of its gains, the plant from FullCar
    r = FullCar().design(spec.road_filter_rad_s)
    w = np.random.default_rng(0).dirichlet(np.full(16, 0.3), size=200)
    worst = np.linalg.eigvals(r.A + r.B_u @ np.tensordot(w, d.gains, axes=1)).real.max()
    assert worst > 0
