import numpy as np
import pytest
import scipy.linalg as sla

from suspension.model.params import VehicleParams
from suspension.model.plant import FullCar, modes, pbh_uncontrollable_modes


def _independent_modes(p: VehicleParams):
    """Eigen analysis written out by hand from the corner equations (not FullCar's matrices)."""
    m, Iyy, Ixx = p.sprung_mass_kg, p.pitch_inertia_kgm2, p.roll_inertia_kgm2
    pos = [(p.a_m, -p.c_m), (p.a_m, p.d_m), (-p.b_m, -p.c_m), (-p.b_m, p.d_m)]
    ks = [p.spring_front_npm] * 2 + [p.spring_rear_npm] * 2
    cs = [p.damper_front_nspm] * 2 + [p.damper_rear_nspm] * 2
    kt = [p.tyre_front_npm] * 2 + [p.tyre_rear_npm] * 2
    mu = [p.unsprung_front_kg] * 2 + [p.unsprung_rear_kg] * 2
    K = np.zeros((7, 7))
    C = np.zeros((7, 7))
    for i, (x, y) in enumerate(pos):
        g = np.zeros(7)
        g[:3] = [1, x, y]
        g[3 + i] = -1
        K += ks[i] * np.outer(g, g)
        C += cs[i] * np.outer(g, g)
        K[3 + i, 3 + i] += kt[i]
    M = np.diag([m, Iyy, Ixx] + mu)
    # Quadratic eigenproblem (l^2 M + l C + K) v = 0 as a generalized linear one.
    Z, I = np.zeros((7, 7)), np.eye(7)
    lam = sla.eigvals(np.block([[Z, I], [-K, -C]]), np.block([[I, Z], [Z, M]]))
    lam = lam[lam.imag > 0]
    wn = np.abs(lam)
    return np.sort(wn / (2 * np.pi)), (-lam.real / wn)[np.argsort(wn)]


def test_modes_match_independent_eigen_and_notes():
    rows = modes()
    f = np.array([r["frequency_hz"] for r in rows])
    z = np.array([r["damping_ratio"] for r in rows])
    f_ref, z_ref = _independent_modes(VehicleParams())
    np.testing.assert_allclose(f, f_ref, rtol=1e-9)
    np.testing.assert_allclose(z, z_ref, rtol=1e-7)
    # NOTES.md: 1.055, 1.195, 1.260 Hz body; 9.25-9.33 Hz wheel hop
    np.testing.assert_allclose(f[:3], [1.055, 1.195, 1.260], atol=6e-4)
    assert 9.24 < f[3] and f[-1] < 9.34
    assert np.all((z[:3] > 0.18) & (z[:3] < 0.235)) and np.all((z[3:] > 0.14) & (z[3:] < 0.15))


def test_mobility_matches_paper_entries():
    p = VehicleParams()
    G = FullCar(p).mobility
    m, Iyy, Ixx, a, b, c, d = 1300, 1842, 550, 1.2, 1.4, 0.7, 0.8
    alpha = 1 + m * a * a / Iyy + m * c * c / Ixx
    delta = 1 - m * a * b / Iyy - m * c * d / Ixx
    omega = 1 + m * b * b / Iyy + m * d * d / Ixx
    np.testing.assert_allclose(m * G[0, 0], alpha)
    np.testing.assert_allclose(m * G[0, 3], delta)
    np.testing.assert_allclose(m * G[3, 3], omega)
    assert np.linalg.matrix_rank(G) == 3


def test_static_loads_sum_to_weight():
    p = VehicleParams()
    car = FullCar(p)
    total = (p.sprung_mass_kg + 2 * p.unsprung_front_kg + 2 * p.unsprung_rear_kg) * p.gravity_mps2
    assert car.static_tyre_load_n.sum() == pytest.approx(total, rel=1e-12)
    assert np.all(car.static_tyre_load_n > 0)
    # Moment balance about the centre of gravity: pitch and roll
    assert car.static_suspension_force_n @ car.l_a == pytest.approx(0, abs=1e-8)
    assert car.static_suspension_force_n @ car.l_c == pytest.approx(0, abs=1e-8)


def test_corner_form_not_stabilizable_minimal_is():
    car = FullCar()
    bad = pbh_uncontrollable_modes(car.corner.A, car.corner.B_u)
    assert bad and all(abs(b) < 1e-5 for b in bad)
    assert pbh_uncontrollable_modes(car.minimal.A, car.minimal.B_u) == []
    d = car.design(0.69)
    assert pbh_uncontrollable_modes(d.A, d.B_u) == []


def test_statespace_export_named_and_consistent():
    import control

    car = FullCar()
    sys = car.to_statespace()
    assert sys.ninputs == 8 and sys.nstates == 14 and sys.noutputs == 19
    assert sys.input_labels[0] == "force_FR" and sys.output_labels[-1] == "roll_accel"
    # DC gain from a uniform road rise: deflections and tyre deflections vanish (static)
    dc = control.dcgain(sys)
    assert np.allclose(dc[4:12, 4:8] @ np.ones(4), 0, atol=1e-9)
    assert not np.allclose(dc[4:8, 4:8], 0, atol=1e-3)  # warp: one corner raised deflects all
