"""The backstepping baseline keeps its wheels damped: linearized closed loop and simulation.

The closed loop's gain is written here from the law's formula (not from the controller's code) and
checked against a finite difference of the controller; its wheel-hop eigenvalues are compared with
the passive car's. A simulation on the mild bump measures the same decay from the tyre deflection.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
import scipy.signal as ss

from suspension import Config, preset
from suspension.controllers.backstepping import WHEEL_DAMPING_FACTOR, BacksteppingController
from suspension.controllers.base import Observation, PassiveController
from suspension.exceptions import ParameterError
from suspension.model.params import load_config
from suspension.model.plant import FullCar
from suspension.simulation.engine import simulate


def gain_from_formula(car: FullCar, c1: float, c2: float, factor: float) -> np.ndarray:
    """(4, 14) K with u = K x: ``pinv(T')(M_b q''_des - T' f_passive) + factor c_s z_u'``."""
    T, Mb = car.T, np.diag(car.body_inertia)
    Ks, Cs = np.diag(car.k_s), np.diag(car.c_s)
    P = np.linalg.pinv(T.T)
    K = np.zeros((4, 14))
    # f_passive = -Ks (T q - z_u) - Cs (T q' - z_u');  q''_des = -(1 + c1 c2) q - (c1 + c2) q'
    K[:, 0:3] = P @ (-(1 + c1 * c2) * Mb + T.T @ Ks @ T)
    K[:, 3:7] = P @ (-T.T @ Ks)
    K[:, 7:10] = P @ (-(c1 + c2) * Mb + T.T @ Cs @ T)
    K[:, 10:14] = P @ (-T.T @ Cs) + factor * Cs
    return K


def gain_by_finite_difference(ctrl: BacksteppingController) -> np.ndarray:
    h = 1e-6
    x = np.vstack([h * np.eye(14), -h * np.eye(14)])
    z = np.zeros((28, 4))
    u = ctrl(Observation(0.0, x, z, z, z), None)
    return (u[:14] - u[14:]).T / (2 * h)


def wheel_hop(eigenvalues: np.ndarray) -> np.ndarray:
    """The eigenvalues (upper half plane) of the modes between 7 and 11 Hz: the wheel hop."""
    f_hz = eigenvalues.imag / (2 * np.pi)
    return eigenvalues[(f_hz > 7.0) & (f_hz < 11.0)]


@pytest.fixture(params=["table2", "heavy"])
def vehicle(request):
    if request.param == "table2":
        return Config().vehicle
    return load_config(Path(__file__).resolve().parents[1] / "examples" / "heavy-car.toml").vehicle


def test_gain_is_the_documented_law(vehicle):
    ctrl = BacksteppingController(vehicle, c1=7.0, c2=12.0, wheel_damping_factor=0.8)
    K = gain_from_formula(FullCar(vehicle), 7.0, 12.0, 0.8)
    assert gain_by_finite_difference(ctrl) == pytest.approx(K, rel=1e-7, abs=1e-3)  # K up to ~2e4 N/m


def test_linearized_wheel_hop_decays_at_least_as_fast_as_the_passive_cars(vehicle):
    car = FullCar(vehicle)
    A, B = car.minimal.A, car.minimal.B_u
    passive = wheel_hop(np.linalg.eigvals(A))
    K = gain_from_formula(car, 10.0, 10.0, WHEEL_DAMPING_FACTOR)
    closed = wheel_hop(np.linalg.eigvals(A + B @ K))
    assert len(passive) == 4 and len(closed) == 4  # one hop mode per wheel (heave, pitch, roll, warp)
    print("wheel hop Re (1/s): passive", np.sort(passive.real), "backstepping", np.sort(closed.real))
    # Every backstepping hop mode decays at least as fast as the passive car's fastest one.
    assert closed.real.max() <= passive.real.min()
    assert np.linalg.eigvals(A + B @ K).real.max() < -5.0  # and the whole loop is stable
    # The default's gain is the controller's (so the statement above is about the shipped law).
    assert gain_by_finite_difference(BacksteppingController(vehicle)) == pytest.approx(K, rel=1e-7, abs=1e-3)


def test_without_wheel_damping_the_hop_is_undamped():
    # The paper's law (factor 0) cancels the damper on the wheels: three hop modes on the imaginary
    # axis, only the warp mode (which the body law does not touch) keeps the passive damping.
    car = FullCar()
    closed = wheel_hop(np.linalg.eigvals(car.minimal.A + car.minimal.B_u @ gain_from_formula(car, 10.0, 10.0, 0.0)))
    assert np.sort(np.abs(closed.real))[:3] == pytest.approx(0.0, abs=1e-6)


def _hop_band(tyre_m: np.ndarray, dt_s: float) -> np.ndarray:
    # 6-12 Hz, 2nd-order Butterworth, zero phase: holds the 8-10 Hz wheel hop, and its own ringing
    # (>= 13 1/s) dies faster than the decay it measures; it rejects the ~1 Hz body motion.
    sos = ss.butter(2, [6.0, 12.0], btype="band", fs=1.0 / dt_s, output="sos")
    return ss.sosfiltfilt(sos, tyre_m, axis=0)


def _decay_rate_per_s(band: np.ndarray, t: np.ndarray, t0: float, t1: float) -> float:
    """Slope of log |peaks| of one corner's wheel-hop oscillation between t0 and t1 (1/s)."""
    peaks, _ = ss.find_peaks(np.abs(band))
    peaks = peaks[(t[peaks] >= t0) & (t[peaks] <= t1)]
    return float(np.polyfit(t[peaks], np.log(np.abs(band[peaks])), 1)[0])


def test_mild_bump_wheel_hop_decays_with_the_ideal_actuator():
    cfg = Config()
    dt = 1e-3
    runs = {name: simulate(cfg.vehicle, preset("mild"), ctrl, duration_s=d, dt_s=dt)
            for name, ctrl, d in (("backstepping", BacksteppingController(cfg.vehicle), 10.0),
                                  ("passive", PassiveController(), 4.0))}
    bs = _hop_band(runs["backstepping"]["tyre_deflection"][:, 0, :], dt)
    t = runs["backstepping"].time_s
    first, last = np.abs(bs[t < 1.0]).max(axis=0), np.abs(bs[t >= 9.0]).max(axis=0)
    print("hop envelope, first second (mm):", first * 1e3, "last / first:", last / first)
    assert np.all(first > 1e-4)  # the bump excites the hop: 0.5 mm
    assert np.all(last < 1e-6 * first)  # gone (the paper's law: 1.2, it does not decay)
    pas = _hop_band(runs["passive"]["tyre_deflection"][:, 0, :], dt)
    tp = runs["passive"].time_s
    # After both axles have left the bump (t > 0.8 s), while the passive hop is above the ~1e-8 m
    # the filter leaks of the body's 1 Hz motion: measured -8.4 (front), -8.8 (rear) 1/s passive,
    # -9.1, -9.7 backstepping; the linearized loops' -8.3 ... -8.6 and -9.2.
    for c, corner in enumerate(("FR", "FL", "RR", "RL")):
        r_bs = _decay_rate_per_s(bs[:, c], t, 1.0, 2.0)
        r_p = _decay_rate_per_s(pas[:, c], tp, 1.0, 2.0)
        print(corner, "decay rate (1/s): backstepping", round(r_bs, 2), "passive", round(r_p, 2))
        assert r_bs <= r_p < -5.0


@pytest.mark.parametrize(("kw", "message"), [
    ({"c1": 0.0}, "backstepping.c1 = 0.0: must be a finite number > 0 (1/s)"),
    ({"c2": math.nan}, "backstepping.c2 = nan: must be a finite number > 0 (1/s)"),
    ({"wheel_damping_factor": -0.1}, "backstepping.wheel_damping_factor = -0.1: must be a finite number >= 0"),
    ({"wheel_damping_factor": math.inf}, "backstepping.wheel_damping_factor = inf: must be a finite number >= 0"),
    ({"wheel_damping_factor": "1"}, "backstepping.wheel_damping_factor = '1': must be a finite number >= 0"),
    ({"wheel_damping_factor": True}, "backstepping.wheel_damping_factor = True: must be a finite number >= 0"),
])
def test_gains_are_validated(kw, message):
    with pytest.raises(ParameterError, match=f"^{re.escape(message)}$"):
        BacksteppingController(**kw)


def test_zero_wheel_damping_is_allowed_and_is_the_papers_law():
    ctrl = BacksteppingController(wheel_damping_factor=0)
    assert ctrl.wheel_damping_ns_per_m.tolist() == [0.0] * 4
    K = gain_from_formula(FullCar(), 10.0, 10.0, 0.0)
    assert gain_by_finite_difference(ctrl) == pytest.approx(K, rel=1e-7, abs=1e-3)
