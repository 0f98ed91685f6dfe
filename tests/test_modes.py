"""Mode labels against closed forms: decoupled body modes, wheel modes under a near-fixed body, the
warp mode that does not load the body."""

import math

import numpy as np
import pytest

from suspension.model.params import VehicleParams
from suspension.model.plant import FullCar, mode_label, modes


def _by_label(rows):
    return {r["label"]: r for r in rows}


def test_decoupled_body_modes_are_labelled_at_their_closed_form_frequencies():
    # k_f a = k_r b, c_f a = c_r b and c = d decouple heave, pitch and roll; near-rigid tyres pin the
    # wheels, so each body mode is m s^2 + c s + k with |p| = sqrt(k / m) exactly.
    a, b, c = 1.2, 1.4, 0.75
    kf, kr, cf, cr = 14000.0, 12000.0, 1400.0, 1200.0
    v = VehicleParams(a_m=a, b_m=b, c_m=c, d_m=c, spring_front_npm=kf, spring_rear_npm=kr,
                      damper_front_nspm=cf, damper_rear_nspm=cr, tyre_front_npm=1e9, tyre_rear_npm=1e9,
                      allow_implausible=True)  # near-rigid tyres: beyond a road vehicle's, deliberately
    rows = _by_label(modes(v))
    k_heave = 2 * (kf + kr)
    k_pitch = 2 * (kf * a ** 2 + kr * b ** 2)
    k_roll = 2 * (kf + kr) * c ** 2
    expect = {"heave": math.sqrt(k_heave / v.sprung_mass_kg), "pitch": math.sqrt(k_pitch / v.pitch_inertia_kgm2),
              "roll": math.sqrt(k_roll / v.roll_inertia_kgm2)}
    for label, w in expect.items():
        assert rows[label]["frequency_hz"] == pytest.approx(w / (2 * math.pi), rel=1e-4)
        assert rows[label]["share"] > 0.999


def test_wheel_modes_under_a_near_fixed_body_are_named_by_their_axle():
    # A body 10^4 times heavier barely moves: each wheel hops at sqrt((k_s + k_t) / m_u) on its own.
    v = VehicleParams(sprung_mass_kg=1.3e7, pitch_inertia_kgm2=1.842e7, roll_inertia_kgm2=5.5e6,
                      unsprung_front_kg=40.0, unsprung_rear_kg=80.0, allow_implausible=True)
    f_front = math.sqrt((v.spring_front_npm + v.tyre_front_npm) / 40.0) / (2 * math.pi)
    f_rear = math.sqrt((v.spring_rear_npm + v.tyre_rear_npm) / 80.0) / (2 * math.pi)
    wheel = [r for r in modes(v) if r["frequency_hz"] > 3.0]
    assert len(wheel) == 4
    for r in wheel:
        front = abs(r["frequency_hz"] - f_front) < 1e-3 * f_front
        rear = abs(r["frequency_hz"] - f_rear) < 1e-3 * f_rear
        assert front != rear, r
        assert r["label"].startswith("wheel hop")
        names = ("front", "FR", "FL") if front else ("rear", "RR", "RL")
        assert any(n in r["label"] for n in names), r


def test_paper_car_labels_warp_exactly_and_body_modes_near_their_uncoupled_estimates():
    p = VehicleParams()
    rows = modes(p)
    labels = [r["label"] for r in rows]
    assert len(set(labels)) == 7 and all(lb.startswith("wheel hop") for lb in labels[3:])
    # Warp, FR and RL against FL and RR, is the one wheel motion that moves no corner of the body
    # (sum w = sum l_a w = sum l_c w = 0): a mode of its own at sqrt((k_s + k_t) / m_u).
    warp = _by_label(rows)["wheel hop, warp"]
    w = math.sqrt((p.spring_front_npm + p.tyre_front_npm) / p.unsprung_front_kg)
    assert warp["frequency_hz"] == pytest.approx(w / (2 * math.pi), rel=1e-9)
    assert warp["share"] == pytest.approx(1.0, abs=1e-9)
    # Body modes: each label on the mode nearest its uncoupled estimate (spring and tyre in series).
    k_eff = p.spring_front_npm * p.tyre_front_npm / (p.spring_front_npm + p.tyre_front_npm)
    est = {"heave": 4 * k_eff / p.sprung_mass_kg,
           "pitch": 2 * k_eff * (p.a_m ** 2 + p.b_m ** 2) / p.pitch_inertia_kgm2,
           "roll": 2 * k_eff * (p.c_m ** 2 + p.d_m ** 2) / p.roll_inertia_kgm2}
    body = rows[:3]
    for label, w2 in est.items():
        f = math.sqrt(w2) / (2 * math.pi)
        nearest = min(body, key=lambda r: abs(r["frequency_hz"] - f))
        assert nearest["label"] == label


def test_mode_label_of_pure_motions_and_bad_shapes():
    car = FullCar()
    assert mode_label(car, np.r_[0, 0.01, 0, 0, 0, 0, 0]) == ("pitch", 1.0)
    assert mode_label(car, np.r_[np.zeros(6), 1.0]) == ("wheel hop RL", 1.0)
    label, share = mode_label(car, np.r_[0, 0, 0, 1.0, 1.0, 0, 0])
    assert label == "wheel hop front, in phase" and share == pytest.approx(1.0)
    label, _ = mode_label(car, np.r_[0, 0, 0, 0, 0, 1.0, -1.0])
    assert label == "wheel hop rear, left/right"
    with pytest.raises(ValueError, match="shape"):
        mode_label(car, np.zeros(7))
    with pytest.raises(ValueError, match="shape"):
        mode_label(car, np.ones(5))
