"""Issue 20.1 and 20.12: a controller of the user's own is checked at the boundary every time it is
called (exactly (N, 4), real, finite), never read by the compiled loop in another shape, never
``None`` for passive; and it is drawn in a colour of its own in every figure of a comparison.
"""

from __future__ import annotations

import numpy as np
import pytest

from suspension.actuators.base import IdealActuator
from suspension.controllers.base import PassiveController, check_forces
from suspension.exceptions import ControllerOutputError, DivergedError, ParameterTypeError
from suspension.model.params import Config, VehicleParams
from suspension.model.road import parse_road, preset
from suspension.registry import make_inner
from suspension.simulation.engine import simulate
from suspension.simulation.run import simulate_stepped
from suspension.studies.compare import compare, write_comparison

MILD = preset("mild")


class Returns:
    """A controller that returns what ``make(n)`` makes for a batch of ``n``."""

    name = "mine"

    def __init__(self, make):
        self.make = make
        self.calls = 0

    def __call__(self, obs, car):
        self.calls += 1
        return self.make(obs.x.shape[0])


class MyInner(IdealActuator):
    """An inner loop of the user's own (a subclass): it runs on the numpy engine."""

    def force(self, s):
        return super().force(s)


BAD = [
    ("(1, 3) for one scenario", lambda n: np.zeros((n, 3)), "returned forces of shape (1, 3); must be (1, 4)"),
    ("(1, 1)", lambda n: np.zeros((n, 1)), "shape (1, 1)"),
    ("(2, 4) for one scenario", lambda n: np.zeros((n + 1, 4)), "shape (2, 4); must be (1, 4)"),
    ("(4,)", lambda n: np.zeros(4), "shape (4,)"),
    ("a scalar", lambda n: 0.0, "shape ()"),
    ("(4, 1) transposed", lambda n: np.zeros((4, n)), "shape (4, 1)"),
    ("None", lambda n: None, "returned None"),
    ("strings", lambda n: np.array([["a"] * 4] * n), "dtype <U1"),
    ("complex", lambda n: np.zeros((n, 4)) + 1j, "dtype complex128"),
    ("bools", lambda n: np.zeros((n, 4), dtype=bool), "dtype bool"),
    ("objects", lambda n: np.array([[object()] * 4] * n), "dtype object"),
    ("a ragged list", lambda n: [[0.0, 0.0], [0.0]], "which is not an array"),
]
PATHS = {
    "kernels (ideal)": lambda: IdealActuator(),
    "kernels (arc)": lambda: make_inner("arc", Config()),
    "numpy (own inner loop)": lambda: MyInner(),
}


@pytest.mark.parametrize("path", list(PATHS))
@pytest.mark.parametrize("what,make,needle", BAD, ids=[b[0] for b in BAD])
def test_a_wrong_output_is_one_error_naming_the_controller(path, what, make, needle):
    ctrl = Returns(make)
    with pytest.raises(ControllerOutputError) as exc:
        simulate(VehicleParams(), MILD, ctrl, PATHS[path](), duration_s=0.05)
    msg = str(exc.value)
    assert msg.startswith("controller 'mine' (Returns) ") and needle in msg, msg
    assert ctrl.calls == 1  # refused at the first call, before any step


def test_the_example_of_the_issue_no_longer_flies_uninitialised_memory():
    """Before: (1, 3) for a batch of one gave an RL force of 2.6e-320 N, read past the array."""
    with pytest.raises(ControllerOutputError, match=r"shape \(1, 3\)"):
        simulate(VehicleParams(), MILD, Returns(lambda n: np.full((n, 3), 100.0)), duration_s=0.2)


def test_a_batch_wants_one_row_per_scenario():
    vehicles = [VehicleParams(), VehicleParams(sprung_mass_kg=1500.0)]
    with pytest.raises(ControllerOutputError, match=r"shape \(1, 4\); must be \(2, 4\): one row per scenario \(2\)"):
        simulate(vehicles, MILD, Returns(lambda n: np.zeros((1, 4))), duration_s=0.05)
    with pytest.raises(ControllerOutputError, match=r"shape \(1, 4\); must be \(2, 4\)"):
        simulate_stepped(vehicles, MILD, Returns(lambda n: np.zeros((1, 4))), IdealActuator(), duration_s=0.05)


def test_a_good_output_of_any_real_type_runs_as_the_float_one():
    ref = simulate(VehicleParams(), MILD, Returns(lambda n: np.full((n, 4), 50.0)), duration_s=0.1)
    for make in (lambda n: [[50, 50, 50, 50]] * n, lambda n: np.full((n, 4), 50, dtype=np.int32),
                 lambda n: np.asfortranarray(np.full((n, 4), 50.0, dtype=np.float32))):
        res = simulate(VehicleParams(), MILD, Returns(make), duration_s=0.1)
        np.testing.assert_array_equal(res["deflection"], ref["deflection"])


def test_a_wrong_shape_later_in_the_run_is_caught_when_it_happens():
    class Late:
        name = "late"

        def __call__(self, obs, car):
            return np.zeros((obs.x.shape[0], 4 if obs.t < 0.05 else 3))

    with pytest.raises(ControllerOutputError, match=r"controller 'late' \(Late\) returned forces of shape \(1, 3\)"):
        simulate(VehicleParams(), MILD, Late(), duration_s=0.1)


def test_the_rate_a_controller_gives_is_checked_too():
    class WithRate:
        name = "with-rate"

        def __call__(self, obs, car):
            return np.zeros((obs.x.shape[0], 4))

        def rate(self, obs, car):
            return np.zeros(4)

    with pytest.raises(ControllerOutputError, match=r"'with-rate' \(WithRate\) rate returned forces of shape \(4,\)"):
        simulate(VehicleParams(), MILD, WithRate(), make_inner("arc", Config()), duration_s=0.05)


def test_a_non_finite_force_stops_its_scenario_naming_the_controller():
    class Inf:
        name = "inf"

        def __call__(self, obs, car):
            u = np.zeros((obs.x.shape[0], 4))
            u[-1, 3] = np.inf if obs.t >= 0.02 else 0.0
            return u

    for inner in (IdealActuator(), MyInner()):  # compiled and numpy engines alike
        res = simulate([VehicleParams()] * 2, MILD, Inf(), inner, duration_s=0.05, labels=["a", "b"])
        assert res.status[0] == "ok"
        assert res.status[1] == ("diverged at t = 0.021 s: controller 'inf' (Inf) returned a force that is not"
                                 " finite (inf N at RL)")
        with pytest.raises(DivergedError, match=r"scenario 1 \(b\)"):
            res.check()


def test_none_is_refused_wherever_a_controller_is_taken():
    with pytest.raises(ParameterTypeError, match="controller = None: must be an outer controller"):
        simulate(VehicleParams(), MILD, None, duration_s=0.05)
    with pytest.raises(ParameterTypeError, match="controller = None"):
        simulate_stepped(VehicleParams(), MILD, None, IdealActuator(), duration_s=0.05)
    from suspension.exceptions import ParameterError

    with pytest.raises(ParameterError, match="controller = 'lqr': the one name simulate takes is 'passive'"):
        simulate(VehicleParams(), MILD, "lqr", duration_s=0.05)
    with pytest.raises(ParameterError, match=r"controllers\['mine'\] = None"):
        compare(Config(), {"mine": None}, MILD, duration_s=0.05)


def test_check_forces_on_its_own():
    assert check_forces(PassiveController(), [[1, 2, 3, 4]], 1).dtype == np.float64
    with pytest.raises(ControllerOutputError, match="scenario 1"):
        check_forces(PassiveController(), np.array([[0.0] * 4, [np.nan] * 4]), 2)


def test_compare_refuses_a_user_controller_of_the_wrong_shape_naming_it():
    with pytest.raises(ControllerOutputError, match=r"controller 'mine' \(Returns\) returned forces of shape"):
        compare(Config(), {"passive": PassiveController(), "mine": Returns(lambda n: np.zeros(4))}, MILD,
                duration_s=0.05)


# ------------------------------------------------------------------------------ 20.12: colours
def _has_colour(png, hex_colour, tol=2.0 / 255):
    import matplotlib.image as mpimg

    rgb = mpimg.imread(png)[..., :3]
    want = np.array([int(hex_colour[i:i + 2], 16) / 255 for i in (1, 3, 5)])
    return bool(np.any(np.all(np.abs(rgb - want) <= tol, axis=-1)))


class Skyhook:
    name = "skyhook"

    def __call__(self, obs, car):
        return -2000.0 * np.asarray(obs.x[:, 7:8]).repeat(4, axis=1)  # against the heave rate


def test_a_user_controller_on_a_random_road_has_a_colour_in_every_figure(tmp_path):
    """Before: write_comparison on an iso8608 road failed with "'skyhook': has no colour"."""
    from suspension.analysis.plots import CONTROLLER_COLOURS, colour_of

    road = parse_road("iso8608:C", seed=1, duration_s=1.0)
    cmp = compare(Config(), {"passive": PassiveController(), "skyhook": Skyhook()}, road, duration_s=1.0)
    written = write_comparison(cmp, tmp_path / "out")
    assert "psd.png" in written and "panels.png" in written
    mine = colour_of("skyhook")
    assert mine not in CONTROLLER_COLOURS.values()
    for png in ("panels.png", "psd.png"):
        assert _has_colour(tmp_path / "out" / png, mine), png
        assert _has_colour(tmp_path / "out" / png, colour_of("passive")), png
        assert not _has_colour(tmp_path / "out" / png, CONTROLLER_COLOURS["lqr"]), png  # not matplotlib's C0


def test_user_colours_are_deterministic_and_apart_from_each_other():
    from suspension.analysis.plots import CONTROLLER_COLOURS, USER_COLOURS, _user_slot, colour_of, controller_colours

    assert not set(USER_COLOURS) & set(CONTROLLER_COLOURS.values())
    labels = [f"c{i}" for i in range(40)]
    by_slot: dict[int, list[str]] = {}
    for label in labels:
        by_slot.setdefault(_user_slot(label), []).append(label)
    a, b = next(v for v in by_slot.values() if len(v) > 1)[:2]  # two labels whose hashes share a colour
    assert colour_of(a) == colour_of(b)
    both = controller_colours(["lqr", a, b])
    assert len(set(both.values())) == 3 and both["lqr"] == CONTROLLER_COLOURS["lqr"]
    assert controller_colours([b, a]) == {b: both[b], a: both[a]}  # whatever the order given
    import subprocess
    import sys

    other = subprocess.run([sys.executable, "-c", "from suspension.analysis.plots import colour_of;"
                            " print(colour_of('skyhook'))"], capture_output=True, text=True, check=True)
    assert other.stdout.strip() == colour_of("skyhook")  # the same in another process (no hash seed)


def test_an_inner_loop_of_the_users_own_is_checked_too():
    """The numpy engine runs an inner loop of the user's own; a wrong shape would broadcast silently."""

    class OneState(IdealActuator):
        name = "one-state"
        n_states = 1

        def __init__(self, force_cols=4, state_cols=1):
            super().__init__()
            self.force_cols, self.state_cols = force_cols, state_cols

        def initial_state(self, n):
            return np.zeros((n, self.state_cols))

        def force(self, s):
            return np.zeros((s.shape[0], self.force_cols))

        def derivative(self, s, f_desired, rel_vel, rel_acc):
            return np.zeros_like(s)

    simulate(VehicleParams(), MILD, PassiveController(), OneState(), duration_s=0.05)  # the right shapes run
    with pytest.raises(ControllerOutputError, match=r"inner loop 'one-state' \(OneState\).force returned an array of"
                                                    r" shape \(1, 3\); must be real numbers of shape \(1, 4\)"):
        simulate(VehicleParams(), MILD, PassiveController(), OneState(force_cols=3), duration_s=0.05)
    with pytest.raises(ControllerOutputError, match=r"initial_state returned an array of shape \(1, 2\)"):
        simulate(VehicleParams(), MILD, PassiveController(), OneState(state_cols=2), duration_s=0.05)
