import numpy as np
import pytest
from scipy import signal as sps

from suspension.controllers.base import Observation
from suspension.model.params import VehicleParams
from suspension.model.plant import FullCar
from suspension.model.road import BumpRoad, ISO8608Road, ProfileRoad, preset
from suspension.simulation.engine import simulate


def test_linear_matches_scipy_lsim_on_exported_statespace(linear_vehicle):
    # A piecewise-linear road with breakpoints on the time grid: lsim(interp=True) is exact for it.
    bump = BumpRoad(0.02, length_m=3.0, speed_mps=10.0, start_m=0.5)
    xs = np.arange(-3.0, 21.0, 10.0 * 5e-4)
    left, right = bump.profile(xs)
    road = ProfileRoad(xs, left, right, speed_mps=10.0)
    res = simulate(linear_vehicle, road, duration_s=2.0, dt_s=5e-4)
    sys = FullCar(linear_vehicle).to_statespace()
    t = res.time_s
    d, _ = road.corner_inputs(t, 2.6)
    u = np.hstack([np.zeros((t.size, 4)), d])
    _, y, _ = sps.lsim((sys.A, sys.B, sys.C, sys.D), u, t, interp=True)
    names = sys.output_labels
    for k, sig in (("body_accel_FR", res["body_accel"][:, 0, 0]), ("deflection_RL", res["deflection"][:, 0, 3]),
                   ("tyre_deflection_FL", res["tyre_deflection"][:, 0, 1]),
                   ("roll_accel", res["roll_accel"][:, 0])):
        ref = y[:, names.index(k)]
        err = np.max(np.abs(sig - ref)) / np.max(np.abs(ref))
        assert err < 1e-6, (k, err)


def test_corner_form_gives_same_corner_signals(linear_vehicle):
    car = FullCar(linear_vehicle)
    dt = 5e-4
    t = np.arange(0, 1.5, dt)
    # Piecewise-linear displacement (exact with interp=True) and its piecewise-constant velocity
    # (exact with zero-order hold): the same road fed to both forms.
    bump = BumpRoad(0.02, length_m=3.0, speed_mps=10.0, start_m=0.5)
    xs = np.arange(-3.0, 16.0, 10.0 * dt)
    left, right = bump.profile(xs)
    road = ProfileRoad(xs, left, right, speed_mps=10.0)
    d, v = road.corner_inputs(t, 2.6)
    m, c = car.minimal, car.corner
    C1, C2 = np.vstack([m.C_accel, m.C_deflection]), np.vstack([c.C_accel, c.C_deflection])
    _, y1, _ = sps.lsim((m.A, m.B_w, C1, np.zeros((8, 4))), d, t, interp=True)
    _, y2, _ = sps.lsim((c.A, c.B_w, C2, np.zeros((8, 4))), v, t, interp=False)
    np.testing.assert_allclose(y2, y1, atol=1e-6 * np.abs(y1).max())


def test_symmetric_car_no_roll_asymmetric_rolls():
    sym = VehicleParams(c_m=0.75, d_m=0.75)
    r = simulate(sym, preset("mild"), duration_s=1.5)
    assert np.abs(r["roll_accel"]).max() < 1e-10
    asym = simulate(VehicleParams(), preset("mild"), duration_s=1.5)
    assert np.abs(asym["roll_accel"]).max() > 1e-3


def test_static_equilibrium():
    r = simulate(VehicleParams(), BumpRoad(0.0), duration_s=0.5)
    assert np.abs(r["body_accel"]).max() == 0 and np.abs(r["deflection"]).max() == 0
    total = (1300 + 240) * 9.81
    assert r["tyre_load"][-1, 0].sum() == pytest.approx(total)


def test_bump_stop_touched_on_malevolent_only():
    from suspension.simulation.metrics import metrics

    mal = metrics(simulate(VehicleParams(), preset("malevolent"), duration_s=3.0))
    mild = metrics(simulate(VehicleParams(), preset("mild"), duration_s=3.0))
    assert mal["bumpstop_contacts_total"] > 0 and max(
        mal[f"peak_deflection_ratio_{c}"] for c in ("FR", "FL", "RR", "RL")) > 1
    assert mild["bumpstop_contacts_total"] == 0


def test_nonlinear_off_is_linear_model(linear_vehicle):
    # 0.12 m bump: with both effects off, response scales exactly with the bump height
    a = simulate(linear_vehicle, BumpRoad(0.12), duration_s=2.0)
    b = simulate(linear_vehicle, BumpRoad(0.06), duration_s=2.0)
    np.testing.assert_allclose(a["deflection"], 2 * b["deflection"], rtol=1e-9, atol=1e-15)


def test_batch_equals_single_runs():
    roads = [preset("mild"), preset("malevolent"), ISO8608Road("D", seed=1, length_m=100)]
    vehicles = [VehicleParams(), VehicleParams(sprung_mass_kg=1500.0), VehicleParams(tyre_liftoff=False)]

    class Skyhook:
        name = "skyhook"

        def __call__(self, obs: Observation, car):
            ysd = np.einsum("nij,nj->ni", car.T, obs.x[:, 7:10])
            return -2000.0 * ysd

    ctrl = Skyhook()
    batch = simulate(vehicles, roads, ctrl, duration_s=1.5)
    for i in range(3):
        single = simulate(vehicles[i], roads[i], ctrl, duration_s=1.5)
        for k in ("body_accel", "deflection", "force", "roll_accel", "tyre_load"):
            np.testing.assert_allclose(batch[k][:, i], single[k][:, 0], rtol=1e-12, atol=1e-12)


def test_results_csv_and_npz(tmp_path):
    from suspension.simulation.results import load_npz

    r = simulate(VehicleParams(), preset("mild"), duration_s=0.2)
    r.to_csv(tmp_path / "t.csv")
    header = (tmp_path / "t.csv").read_text().splitlines()[0].split(",")
    for c in ("FR", "FL", "RR", "RL"):
        for s in ("body_accel", "deflection", "tyre_deflection", "road", "force"):
            assert f"{s}_{c}" in header
    assert {"time_s", "heave_accel", "pitch_accel", "roll_accel"} <= set(header)
    r.to_npz(tmp_path / "r.npz")
    back = load_npz(tmp_path / "r.npz")
    np.testing.assert_array_equal(back["deflection"], r["deflection"])
    assert back.units["force"] == "N"
