"""The structured H2 synthesis on ISO 8608 roads (suspension.design.h2) and the Wk weighting it
shares with the metrics (suspension.model.comfort), each checked against something it does not
compute itself: ISO 2631-1's table, python-control's frequency response, finite differences,
an eigen-decomposition integral (certificate.iso_road_ratios)."""

import numpy as np
import pytest

from suspension.design import h2
from suspension.design.certificate import iso_road_ratios
from suspension.exceptions import DesignError
from suspension.model.comfort import wk_gain, wk_polynomials, wk_statespace
from suspension.model.params import VehicleParams
from suspension.model.plant import FullCar

FMAX = 13350.0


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


def test_the_metrics_discrete_wk_is_the_same_weighting():
    """The run's Wk (a bilinear transform of the sections) matches the continuous one well below Nyquist."""
    from scipy import signal

    from suspension.simulation.metrics import wk_sos

    dt = 1e-4
    f = np.array([0.5, 1.0, 4.0, 8.0, 20.0])
    _, h = signal.sosfreqz(wk_sos(dt), worN=f, fs=1 / dt)
    assert np.allclose(np.abs(h), wk_gain(f), rtol=2e-3)


@pytest.fixture(scope="module")
def model():
    return h2.road_spectrum_model(VehicleParams(), FMAX, speeds_mps=(15.0,), points=40, lag_radps=550.0)


def _small_gain(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return 150.0 * rng.standard_normal((4, 14))  # small: still stabilizing


def test_cost_gradient_matches_finite_differences(model):
    K = _small_gain(3)
    assert model.stable(K)
    w = np.zeros((1, len(h2.GROUPS), 4))
    w[0] = np.array([[1.0], [0.5], [2.0], [0.3], [0.1]])
    J, G = model.cost_grad(K, w)
    for i, j in [(0, 0), (1, 7), (2, 10), (3, 13), (0, 5)]:
        d = 1e-3 * max(1.0, abs(K[i, j]))
        Kp, Km = K.copy(), K.copy()
        Kp[i, j] += d
        Km[i, j] -= d
        fd = (model.cost_grad(Kp, w)[0] - model.cost_grad(Km, w)[0]) / (2 * d)
        assert abs(fd - G[i, j]) <= 1e-5 * max(abs(fd), 1e-3 * abs(J)), (i, j, fd, G[i, j])


def test_pole_penalty_gradient_matches_finite_differences():
    m = FullCar(VehicleParams()).minimal
    K = _small_gain(5) * 20  # fast enough that some poles leave a 60 rad/s disk
    P, G = h2._pole_penalty(m.A, m.B_u, K, 60.0, 3.0)
    assert P > 0
    for i, j in [(0, 0), (1, 9), (3, 13)]:
        d = 1e-4 * max(1.0, abs(K[i, j]))
        Kp, Km = K.copy(), K.copy()
        Kp[i, j] += d
        Km[i, j] -= d
        fd = (h2._pole_penalty(m.A, m.B_u, Kp, 60.0, 3.0)[0] - h2._pole_penalty(m.A, m.B_u, Km, 60.0, 3.0)[0]) / (2 * d)
        assert abs(fd - G[i, j]) <= 1e-4 * max(abs(fd), 1e-6), (i, j, fd, G[i, j])


def test_cost_hessian_and_variance_gradients_match_finite_differences():
    """The exact Hessian of the weighted cost (the Newton descent's model) against finite differences
    of the gradient, and each variance's gradient against finite differences of the variances, with
    the inner loop's lag in the model."""
    lagged = h2.road_spectrum_model(VehicleParams(), FMAX, speeds_mps=(10.0, 20.0), points=30, lag_radps=500.0)
    K = _small_gain(3)
    w = np.zeros((2, len(h2.GROUPS), 4))
    w[:] = np.array([[1.0], [0.5], [2.0], [0.3], [0.1]])
    J, G, v, H, dv = lagged.cost_grad_hess(K, w)
    assert J == pytest.approx(lagged.cost_grad(K, w)[0], rel=1e-12)
    np.testing.assert_allclose(G, lagged.cost_grad(K, w)[1], rtol=0, atol=1e-12 * np.abs(G).max())
    np.testing.assert_allclose(H, H.T, rtol=0, atol=1e-12 * np.abs(H).max())
    for i, j in [(0, 0), (1, 7), (2, 10), (3, 13)]:
        d = 1e-3 * max(1.0, abs(K[i, j]))
        Kp, Km = K.copy(), K.copy()
        Kp[i, j] += d
        Km[i, j] -= d
        fd = (lagged.cost_grad(Kp, w)[1] - lagged.cost_grad(Km, w)[1]).ravel() / (2 * d)
        assert np.abs(fd - H[14 * i + j]).max() <= 1e-6 * np.abs(fd).max(), (i, j)
        fdv = (lagged.variances(Kp) - lagged.variances(Km)) / (2 * d)
        assert np.abs(fdv - dv[..., 14 * i + j]).max() <= 1e-6 * np.abs(fdv).max(), (i, j)


@pytest.mark.parametrize("lag", [500.0, None])
def test_the_modal_solves_equal_the_batched_inverses(lag):
    """One eigendecomposition of the loop (the lag as its states) per evaluation gives the cost, its
    gradient, the variances and the Hessian the batched inverses of ``jw I - A - l B K`` give."""
    m = h2.road_spectrum_model(VehicleParams(), FMAX, speeds_mps=(5.0, 20.0), points=30, lag_radps=lag)
    K = 0.03 * np.random.default_rng(7).standard_normal((4, 14)) * h2._spectrum_scale(m)[None]
    assert m.stable(K) and m._modes(K)[1] is not None  # the modal path is the one taken
    w = np.random.default_rng(8).uniform(0.1, 1.0, (2, len(h2.GROUPS), 4))
    w[:, h2.GROUPS.index("travel")] = 0.0  # a group without weight: its gradient rows are skipped
    for a, b in zip(m.cost_grad_variances(K, w), m.cost_grad_variances(K, w, modal=False), strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-10 * np.abs(b).max())
    for a, b in zip(m.cost_grad_hess(K, w), m.cost_grad_hess(K, w, modal=False), strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-10 * np.abs(b).max())


def test_a_nearly_defective_loop_is_solved_by_the_inverses():
    """Where two poles merge (a Jordan block split by 1e-9) the eigenvector matrix is ill-conditioned:
    the modal form is refused and the batched inverses give the numbers, which equal those of the
    model asked for inverses outright."""
    from dataclasses import replace

    m = h2.road_spectrum_model(VehicleParams(), FMAX, speeds_mps=(10.0,), points=20)
    rng = np.random.default_rng(1)
    J = np.diag(-np.linspace(2.0, 60.0, 14))
    J[0, 0], J[1, 1], J[0, 1] = -5.0, -5.0 + 1e-9, 3.0  # a pair of poles merging
    T = np.eye(14) + 0.3 * rng.standard_normal((14, 14))
    near = replace(m, A=T @ J @ np.linalg.inv(T))
    K = np.zeros((4, 14))
    assert near.stable(K) and near._modes(K)[1] is None
    w = np.ones((1, len(h2.GROUPS), 4))
    for a, b in zip(near.cost_grad_variances(K, w), near.cost_grad_variances(K, w, modal=False), strict=True):
        np.testing.assert_array_equal(a, b)
    fd = (near.cost_grad(K + 1e-3 * np.eye(4, 14), w)[0] - near.cost_grad(K - 1e-3 * np.eye(4, 14), w)[0]) / 2e-3
    G = near.cost_grad(K, w)[1]
    assert abs(fd - np.trace(G @ np.eye(4, 14).T)) <= 1e-5 * abs(fd)


def test_the_quasi_newton_start_is_the_inverse_of_newtons_hessian():
    """BFGS starts from Newton's curvature: on the coordinates ``k = U z`` the start inverts ``U H U'``,
    it is positive definite, and a negative curvature is lifted rather than inverted."""
    rng = np.random.default_rng(2)
    U = np.linalg.qr(rng.standard_normal((10, 6)))[0]
    A = rng.standard_normal((6, 6))
    H = A @ A.T + 0.5 * np.eye(6)
    Hinv = h2._inverse_hessian_start(U, H)
    np.testing.assert_allclose(Hinv @ (U @ H @ U.T) @ U, U, atol=1e-10)
    assert np.linalg.eigvalsh(Hinv).min() > 0
    H[0, 0] = -50.0  # an indefinite Hessian where Newton stalled
    assert np.linalg.eigvalsh(h2._inverse_hessian_start(U, H)).min() > 0


def test_pole_penalty_hessian_matches_finite_differences():
    m = FullCar(VehicleParams()).minimal
    K = _small_gain(5) * 20
    P, G, H = h2._pole_penalty(m.A, m.B_u, K, 60.0, 3.0, hessian=True)
    assert P > 0 and np.array_equal(G, h2._pole_penalty(m.A, m.B_u, K, 60.0, 3.0)[1])
    for i, j in [(0, 0), (1, 9), (3, 13), (2, 4)]:
        d = 1e-5 * max(1.0, abs(K[i, j]))
        Kp, Km = K.copy(), K.copy()
        Kp[i, j] += d
        Km[i, j] -= d
        fd = (h2._pole_penalty(m.A, m.B_u, Kp, 60.0, 3.0)[1] - h2._pole_penalty(m.A, m.B_u, Km, 60.0, 3.0)[1]).ravel()
        fd /= 2 * d
        assert np.abs(fd - H[14 * i + j]).max() <= 1e-4 * np.abs(fd).max(), (i, j)


def test_the_newton_descent_finds_a_quadratics_minimum_and_reports_a_stall():
    rng = np.random.default_rng(0)
    A = rng.standard_normal((6, 6))
    H = A @ A.T + 0.1 * np.eye(6)
    b = rng.standard_normal(6)

    def f(z, derivatives):
        J = 0.5 * z @ H @ z - b @ z
        return (J, H @ z - b, H) if derivatives else (J,)

    z, it, converged = h2._trust_newton(f, np.zeros(6), 50)
    assert converged and it < 30
    np.testing.assert_allclose(z, np.linalg.solve(H, b), rtol=1e-6)

    def kink(z, derivatives):  # |z|: no Newton model holds at the kink, the descent says so
        J = float(np.sum(np.abs(z - 1.0)))
        return (J, np.sign(z - 1.0), np.zeros((6, 6))) if derivatives else (J,)

    _, _, converged = h2._trust_newton(kink, np.zeros(6), 200)
    assert not converged


def test_passive_responses_equal_python_control_frequency_response(model):
    """The model's tyre-load response of the passive car, each track, against python-control's
    frequency response of the same realization with the same road input vector."""
    control = pytest.importorskip("control")
    car = FullCar(VehicleParams())
    m = car.minimal
    g = model.grid[0]
    h = model.responses(np.zeros((4, 14)), 0)  # (F, groups x 4, 2)
    k = h2.GROUPS.index("tyre")
    scale = car.k_t / car.static_tyre_load_n
    C = np.diag(scale) @ m.C_tyre
    sys = control.ss(m.A, m.B_w, C, -np.diag(scale))  # road displacement at each corner -> tyre load
    for track in range(2):
        for i in (0, 7, 25):
            ref = sys(1j * g["w"][i]) @ g["V"][i, :, track]  # the track's corners, the rear delayed
            assert np.allclose(h[i, 4 * k:4 * k + 4, track], ref, rtol=1e-9, atol=1e-12)


def test_ratios_agree_with_an_independent_eigen_decomposition_integral():
    """The design model's RMS ratios (log grid, solve per frequency) and the certificate's
    (uniform grid, closed-loop eigen-decomposition) for a nonzero gain, with an ideal actuator."""
    K = _small_gain(1)
    fine = h2.road_spectrum_model(VehicleParams(), FMAX, speeds_mps=(20.0,), points=400)
    r = fine.ratios(K)
    ref = iso_road_ratios(VehicleParams(), K, 20.0, points=20000)
    for name in ("tyre", "travel"):
        assert np.allclose(r[name][0], ref[name], rtol=3e-3), name


@pytest.mark.slow
def test_a_comfort_gain_meets_its_bounds_and_is_more_comfortable():
    """Table 2's car as the balanced preset designs it (three speeds, the inner loop's lag): the
    bounds hold when recomputed independently, the bound is spent on comfort, the poles lie in
    their region."""
    v = VehicleParams()
    decay = h2.MIN_DECAY_FRACTION * h2.slowest_decay_per_s(v)
    K, info = h2.comfort_gain(v, force_scale_n=FMAX, max_pole_radps=184.0, min_decay_per_s=decay, lag_radps=550.0)
    assert K.shape == (4, 18) and not K[:, 14:].any()  # no gain on the road height
    for speed in h2.DESIGN_SPEEDS_MPS:
        ref = iso_road_ratios(v, K, speed, points=20000)
        assert ref["tyre"].max() <= 1.0 + 3e-3 and ref["travel"].max() <= 1.0 + 3e-3
        assert ref["tyre"].max() >= 0.97  # the bound is spent on comfort
    assert info["ratios"]["wk"].max() < 0.95
    m = FullCar(v).minimal
    lam = np.linalg.eigvals(m.A + m.B_u @ K[:, :14])
    assert np.abs(lam).max() <= 184.0 and -lam.real.max() >= decay * (1 - 1e-9)


def test_the_default_cars_comfort_gain_keeps_its_bounds_and_pole_region():
    """The shipped balanced design of the default car: its comfort gain's RMS tyre load and travel
    at every design speed, recomputed on a finer grid than the certificate's, and its poles."""
    from suspension import Config
    from suspension.design import DesignCache
    from suspension.registry import design_for

    cfg = Config()
    d = design_for("fuzzy-hinf", cfg, preset="balanced", cache=DesignCache.from_environment())
    assert d.spec.comfort_synthesis == "h2" and not d.gains[:, :, 14:].any()
    for speed in h2.DESIGN_SPEEDS_MPS:
        ref = iso_road_ratios(cfg.vehicle, d.gains[0], speed, points=20000)
        assert ref["tyre"].max() <= 1.0 + 3e-3 and ref["travel"].max() <= 1.0 + 3e-3
    m = FullCar(cfg.vehicle).minimal
    decay = h2.MIN_DECAY_FRACTION * h2.slowest_decay_per_s(cfg.vehicle)
    for j in (0, len(d.gains) - 1):  # comfort, clearance
        lam = np.linalg.eigvals(m.A + m.B_u @ d.gains[j][:, :14])
        assert np.abs(lam).max() <= d.spec.max_pole_radps and -lam.real.max() >= decay * (1 - 1e-6)


def test_impossible_bounds_are_refused_naming_them():
    from suspension.exceptions import DesignError

    with pytest.raises(DesignError, match="tyre load <= 0.3"):
        h2.comfort_gain(VehicleParams(), force_scale_n=FMAX, tyre_load_ratio=0.3, travel_ratio=0.3,
                        speeds_mps=(20.0,), points=20, max_iterations=200)


def _descent(n: int, fail: bool = False) -> np.ndarray:
    if fail:
        raise DesignError("no gain met the bounds")
    return np.linalg.eigvals(np.random.default_rng(n).standard_normal((n, n)))


def test_the_clearance_descent_in_a_forked_child_gives_the_serial_numbers(monkeypatch):
    """h2_gains runs the clearance descent in a forked child meanwhile: its value is the serial call's
    to the bit, its DesignError is raised here with its message, and where no child can be forked the
    call is made here."""
    import multiprocessing

    from suspension.design.solve import _Concurrent

    c = _Concurrent(_descent, 40)
    np.testing.assert_array_equal(c.result(), _descent(40))
    assert c.forked
    with pytest.raises(DesignError, match="no gain met the bounds"):
        _Concurrent(_descent, 5, fail=True).result()
    c = _Concurrent(_descent, 40)
    c.cancel()  # the comfort descent failed: the child is stopped, the call is not made
    monkeypatch.setattr(multiprocessing, "get_all_start_methods", lambda: ["spawn"])
    c = _Concurrent(_descent, 40)
    np.testing.assert_array_equal(c.result(), _descent(40))
    assert not c.forked
