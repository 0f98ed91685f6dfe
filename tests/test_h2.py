"""The comfort rule's structured H2 synthesis (design.h2), against independent references."""

import numpy as np
import pytest

from suspension.design import h2
from suspension.model.comfort import wk_gain, wk_polynomials, wk_statespace
from suspension.model.params import VehicleParams

ALPHA, FMAX = 0.69, 13350.0


@pytest.fixture(scope="module")
def model():
    return h2.comfort_model(VehicleParams(), ALPHA, FMAX)


def test_wk_gain_is_iso_2631_table_3():
    # ISO 2631-1:1997 Table 3, Wk (x1000): 1 Hz 482, 2 Hz 531, 4 Hz 967, 8 Hz 1036, 16 Hz 768, 31.5 Hz 405
    table = {1.0: 0.482, 2.0: 0.531, 4.0: 0.967, 8.0: 1.036, 16.0: 0.768, 31.5: 0.405}
    for f, g in table.items():
        assert abs(float(wk_gain(f)) - g) < 0.006, f


def test_wk_statespace_is_the_polynomial_product():
    sections = ("high_pass", "transition", "upward_step")
    A, B, C, D = wk_statespace(sections)
    num, den = wk_polynomials(sections)
    for f in (0.3, 1.0, 5.0, 40.0):
        s = 2j * np.pi * f
        ss = (C @ np.linalg.solve(s * np.eye(len(A)) - A, B) + D)[0, 0]
        assert abs(ss - np.polyval(num, s) / np.polyval(den, s)) < 1e-9 * abs(ss)


def test_cost_gradient_matches_finite_differences(model):
    rng = np.random.default_rng(3)
    K = np.zeros((4, 18))
    K[:, :14] = 200.0 * rng.standard_normal((4, 14))  # small: still stabilizing
    w = {"wk": np.ones(4), "accel": np.full(4, 0.5), "tyre": np.full(4, 2.0), "travel": np.full(4, 0.3),
         "force": np.full(4, 0.1)}
    J, G = h2.h2_cost(model, K, w)
    for (i, j) in [(0, 0), (1, 7), (2, 10), (3, 16), (0, 13)]:
        h = 1e-3 * max(1.0, abs(K[i, j]))
        Kp, Km = K.copy(), K.copy()
        Kp[i, j] += h
        Km[i, j] -= h
        fd = (h2.h2_cost(model, Kp, w)[0] - h2.h2_cost(model, Km, w)[0]) / (2 * h)
        assert abs(fd - G[i, j]) <= 1e-5 * max(abs(fd), 1e-3 * abs(J)), (i, j, fd, G[i, j])


def test_passive_variances_equal_python_control_h2_norm(model):
    control = pytest.importorskip("control")
    from suspension.model.plant import FullCar

    car = FullCar(VehicleParams())
    r = car.design(ALPHA)
    static = car.static_tyre_load_n
    for c in range(4):
        # the tyre load of corner c over static, road velocity in at every corner (unit intensity)
        C = (car.k_t[c] / static[c]) * r.C_tyre[c:c + 1]
        sys = control.ss(r.A, r.B_w, C, np.zeros((1, 4)))
        assert control.norm(sys, p=2) ** 2 == pytest.approx(model.passive["tyre"][c], rel=1e-8)


def test_variances_equal_a_frequency_domain_integral(model):
    """The Lyapunov variances against the integral of |H(jw)|^2 over frequency, for a nonzero gain."""
    rng = np.random.default_rng(1)
    K = np.zeros((4, 18))
    K[:, :14] = 300.0 * rng.standard_normal((4, 14))
    v = h2.variances(model, K)
    Acl = model.A.copy()
    Acl[:, :] += model.B @ np.hstack([K, np.zeros((4, model.n - 18))])
    w = np.concatenate([np.linspace(0, 50, 20001)[1:], np.geomspace(50, 1e5, 20000)])
    for name in ("wk", "tyre"):
        C, D = model.C[name]
        Ck = C + D @ np.hstack([K, np.zeros((4, model.n - 18))])
        H = np.array([Ck @ np.linalg.solve(1j * x * np.eye(model.n) - Acl, model.W) for x in w])  # (F, 4, 4)
        psd = np.sum(np.abs(H) ** 2, axis=2)  # (F, 4): each output, all four inputs
        integral = np.trapezoid(psd, w, axis=0) / np.pi  # two-sided: (1/2pi) int_-inf^inf = (1/pi) int_0^inf
        assert np.allclose(integral, v[name], rtol=2e-3), name


def test_static_gain_is_close_to_the_dynamic_lq_optimum(model):
    """A static gain cannot beat the full-information LQ optimum (Wk states fed back too); the
    structured descent comes within a few percent of it."""
    from scipy import linalg

    w = {"wk": np.ones(4), "accel": np.ones(4), "tyre": np.full(4, 1.0), "travel": np.full(4, 0.1),
         "force": np.full(4, 1e-2)}
    K, info = h2.structured_h2(model, w)
    rows_C, rows_D = [], []
    for name, (C, D) in model.C.items():
        s = np.sqrt(w[name] / model.passive[name])[:, None]
        rows_C.append(s * C)
        rows_D.append(s * D)
    Cz, Dz = np.vstack(rows_C), np.vstack(rows_D)
    R = Dz.T @ Dz
    P = linalg.solve_continuous_are(model.A, model.B, Cz.T @ Cz, R, s=Cz.T @ Dz)
    lq = float(np.trace(model.W.T @ P @ model.W))
    assert lq <= info["cost"] <= 1.05 * lq


CARS = {
    "table2": VehicleParams(),
    "symmetric": VehicleParams(c_m=0.75, d_m=0.75),
    "compact": VehicleParams(sprung_mass_kg=900, pitch_inertia_kgm2=1100, roll_inertia_kgm2=350, a_m=1.0, b_m=1.5,
                             c_m=0.72, d_m=0.72, spring_front_npm=18000, spring_rear_npm=16000,
                             damper_front_nspm=1200, damper_rear_nspm=1000, unsprung_front_kg=35,
                             unsprung_rear_kg=30, tyre_front_npm=180000, tyre_rear_npm=180000, rattle_limit_m=0.07),
}


@pytest.mark.parametrize("name", sorted(CARS))
def test_comfort_gain_meets_its_bounds_and_is_more_comfortable(name):
    K, info = h2.comfort_gain(CARS[name], road_filter_rad_s=ALPHA, force_scale_n=FMAX, max_pole_radps=184.0)
    m = h2.comfort_model(CARS[name], ALPHA, FMAX)
    r = h2.ratios(m, K)  # recomputed, not the info record's
    assert r["tyre"].max() <= 0.95 and r["travel"].max() <= 1.0
    assert r["tyre"].max() >= 0.94  # the bound is active: the design spends it on comfort
    assert r["wk"].max() < 0.95 and r["accel"].max() < 0.9
    ev = np.linalg.eigvals(m.A[:18, :18] + m.B[:18] @ K)
    assert np.abs(ev).max() < 184.0 and ev.real.max() < 0
