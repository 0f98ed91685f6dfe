"""The closed-loop export against python-control's own feedback on the open-loop export, the passive
car against a transfer function built by hand from the equations of motion, and a gain that is a
spring against the car with that spring."""

import numpy as np
import pytest

from suspension.analysis.closedloop import closed_loop, closed_loop_poles, rule_closed_loop
from suspension.controllers.statefbk import lqr_gain
from suspension.exceptions import ParameterError
from suspension.model.params import VehicleParams
from suspension.model.plant import FullCar

FREQS_HZ = np.array([0.1, 0.7, 1.1, 2.5, 6.0, 9.3, 15.0, 30.0])


def _response(sys, freqs_hz=FREQS_HZ):
    """(n_freq, n_out, n_in) complex response, evaluated by python-control."""
    return np.stack([np.asarray(sys(2j * np.pi * f)) for f in freqs_hz])


def _feedback_reference(vehicle, K):
    """control.feedback on the open-loop export, with the state and road measured as outputs."""
    import control

    plant = FullCar(vehicle).to_statespace()
    n, ny = plant.nstates, plant.noutputs
    A, B, C, D = (np.asarray(m) for m in (plant.A, plant.B, plant.C, plant.D))
    C_aug = np.vstack([C, np.eye(n), np.zeros((4, n))])
    D_aug = np.vstack([D, np.zeros((n, 8)), np.hstack([np.zeros((4, 4)), np.eye(4)])])
    measured = control.ss(A, B, C_aug, D_aug)
    K_full = np.zeros((8, ny + n + 4))  # force = K_x x + K_r road; the road inputs get no feedback
    K_full[:4, ny:ny + n] = K[:, :n]
    if K.shape[1] == 18:
        K_full[:4, ny + n:] = K[:, n:]
    static = control.ss(np.zeros((0, 0)), np.zeros((0, K_full.shape[1])), np.zeros((8, 0)), K_full)
    loop = control.feedback(measured, static, sign=+1)
    return loop[:ny, 4:8]  # plant outputs per road input


@pytest.mark.parametrize("which", ["lqr", "random18"])
def test_closed_loop_equals_control_feedback_on_the_open_loop_export(which):
    vehicle = VehicleParams()
    if which == "lqr":
        K = lqr_gain(vehicle)
    else:  # an H-infinity-shaped gain: plant states and road-filter states
        K = np.random.default_rng(7).normal(scale=2e3, size=(4, 18))
    cl = closed_loop(vehicle, K)
    ref = _feedback_reference(vehicle, K)
    got = _response(cl)[:, :19, :]
    np.testing.assert_allclose(got, _response(ref), rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(np.sort_complex(cl.poles()), np.sort_complex(ref.poles()), rtol=1e-8)
    assert list(cl.input_labels) == ["road_FR", "road_FL", "road_RR", "road_RL"]
    assert list(cl.output_labels[:19]) == list(FullCar(vehicle).to_statespace().output_labels)
    # the force outputs are K [x, road]: at DC with x from the steady state
    x_dc = np.linalg.solve(-np.asarray(cl.A), np.asarray(cl.B))
    road_part = K[:, 14:] if K.shape[1] == 18 else 0.0
    np.testing.assert_allclose(np.asarray(cl.dcgain())[19:], K[:, :14] @ x_dc + road_part, rtol=1e-9, atol=1e-9)


def _hand_passive(p: VehicleParams, freqs_hz):
    """Body accel, deflection and tyre deflection per road displacement, from (M s^2 + C s + K) q = E y0."""
    pos = [(p.a_m, -p.c_m), (p.a_m, p.d_m), (-p.b_m, -p.c_m), (-p.b_m, p.d_m)]
    ks = [p.spring_front_npm] * 2 + [p.spring_rear_npm] * 2
    cs = [p.damper_front_nspm] * 2 + [p.damper_rear_nspm] * 2
    kt = [p.tyre_front_npm] * 2 + [p.tyre_rear_npm] * 2
    mu = [p.unsprung_front_kg] * 2 + [p.unsprung_rear_kg] * 2
    K, C = np.zeros((7, 7)), np.zeros((7, 7))
    G = np.zeros((4, 7))  # corner deflection rows
    for i, (x, y) in enumerate(pos):
        g = np.zeros(7)
        g[:3] = [1, x, y]
        g[3 + i] = -1
        G[i] = g
        K += ks[i] * np.outer(g, g)
        C += cs[i] * np.outer(g, g)
        K[3 + i, 3 + i] += kt[i]
    M = np.diag([p.sprung_mass_kg, p.pitch_inertia_kgm2, p.roll_inertia_kgm2] + mu)
    E = np.vstack([np.zeros((3, 4)), np.diag(kt)])
    out = []
    for f in freqs_hz:
        s = 2j * np.pi * f
        Q = np.linalg.solve(M * s ** 2 + C * s + K, E)  # (7, 4) q per road displacement
        T = np.array([[1, x, y] for x, y in pos])
        accel = s ** 2 * T @ Q[:3]
        defl = G @ Q
        tyre = Q[3:] - np.eye(4)
        out.append(np.vstack([accel, defl, tyre]))
    return np.stack(out)


def test_passive_closed_loop_equals_the_hand_built_transfer_function():
    p = VehicleParams(sprung_mass_kg=1450.0, spring_rear_npm=21000.0, damper_front_nspm=1300.0,
                      unsprung_rear_kg=72.0, tyre_front_npm=210000.0)
    got = _response(closed_loop(p))[:, :12, :]
    np.testing.assert_allclose(got, _hand_passive(p, FREQS_HZ), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(_response(closed_loop(p, np.zeros((4, 18))))[:, :12, :], got, rtol=0, atol=0)


def test_a_gain_that_is_a_spring_and_a_damper_is_the_car_with_them():
    p = VehicleParams()
    car = FullCar(p)
    dk, dc = 5000.0, 700.0  # u = -dk d - dc d', d = D q: a stiffer, more damped suspension
    K = -np.hstack([dk * car.D, dc * car.D])
    stiffer = p.replace(spring_front_npm=p.spring_front_npm + dk, spring_rear_npm=p.spring_rear_npm + dk,
                        damper_front_nspm=p.damper_front_nspm + dc, damper_rear_nspm=p.damper_rear_nspm + dc)
    np.testing.assert_allclose(_response(closed_loop(p, K))[:, :19], _response(closed_loop(stiffer))[:, :19],
                               rtol=1e-9, atol=1e-12)


def test_rule_closed_loop_takes_the_rule_numbered_from_one():
    gains = np.random.default_rng(3).normal(scale=1e3, size=(16, 4, 18))
    a = rule_closed_loop(None, gains, 5)
    assert a.name == "rule_5"
    np.testing.assert_array_equal(np.asarray(a.A), np.asarray(closed_loop(None, gains[4]).A))
    np.testing.assert_array_equal(np.asarray(closed_loop(None, lqr_gain()[None]).A),
                                  np.asarray(closed_loop(None, lqr_gain()).A))


@pytest.mark.parametrize("bad, match", [
    (np.zeros((4, 15)), r"gain: shape \(4, 15\)"), (np.zeros((2, 4, 14)), r"gain: shape \(2, 4, 14\)"),
    (np.full((4, 14), np.nan), "NaN"),
])
def test_closed_loop_refuses_bad_gains(bad, match):
    with pytest.raises(ParameterError, match=match):
        closed_loop(None, bad)


@pytest.mark.parametrize("rule", [0, 17, 1.0, True])
def test_rule_closed_loop_refuses_a_rule_out_of_range(rule):
    with pytest.raises(ParameterError, match="rule = "):
        rule_closed_loop(None, np.zeros((16, 4, 18)), rule)


def test_closed_loop_poles_refuses_an_unstable_loop():
    car = FullCar()
    K = np.hstack([1e6 * car.D, np.zeros((4, 7))])  # a negative spring far stronger than the tyres
    with pytest.raises(ParameterError, match="not stable"):
        closed_loop_poles(closed_loop(None, K))
    assert closed_loop_poles(closed_loop(None, lqr_gain())).real.max() < 0
