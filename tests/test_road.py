import numpy as np
import pytest

from suspension.params import ParameterError
from suspension.road import ISO_CLASSES, BumpRoad, ISO8608Road, ProfileRoad, StepRoad, parse_road, preset


def test_bump_shape_and_rear_delay():
    r = BumpRoad(0.1, length_m=4.0, speed_mps=8.0, start_m=2.0)
    wb = 2.6
    t = np.linspace(0, 2, 2001)
    d, v = r.corner_inputs(t, wb)
    assert d[:, 0].max() == pytest.approx(0.1, abs=1e-6)
    # rear follows front by wheelbase / speed
    lag = wb / 8.0
    i = np.argmax(d[:, 0])
    j = np.argmax(d[:, 2])
    assert t[j] - t[i] == pytest.approx(lag, abs=1e-3)
    # velocity is the time derivative of displacement
    np.testing.assert_allclose(np.gradient(d[:, 0], t), v[:, 0], atol=2e-3)


def test_sides():
    d, _ = BumpRoad(0.05, side="left").corner_inputs(np.array([0.35]), 2.6)
    assert d[0, 1] > 0 and d[0, 0] == 0 and d[0, 3] == 0


def test_presets():
    assert preset("mild").height_m == 0.03 and preset("malevolent").height_m == 0.12
    with pytest.raises(ParameterError, match="unknown preset"):
        preset("bumpy")


def test_iso8608_seeded_and_roughness():
    a = ISO8608Road("C", seed=3, length_m=2000)
    b = ISO8608Road("C", seed=3, length_m=2000)
    c = ISO8608Road("C", seed=4, length_m=2000)
    x = np.linspace(0, 1900, 50001)
    assert np.array_equal(a.profile(x)[0], b.profile(x)[0])
    assert not np.array_equal(a.profile(x)[0], c.profile(x)[0])
    # Displacement variance = integral of the PSD between n_min and n_max (Parseval)
    n = np.linspace(0.011, 10, 200001)
    var = np.trapezoid(ISO_CLASSES["C"] * (n / 0.1) ** -2, n)
    left, right = a.profile(x)
    assert np.var(left) == pytest.approx(var, rel=0.25)
    assert abs(np.corrcoef(left, right)[0, 1]) < 0.2  # independent tracks


def test_csv_profile(tmp_path):
    p = tmp_path / "r.csv"
    p.write_text("x_m,left_m,right_m\n0,0,0\n1,0.1,0\n2,0.1,0.05\n")
    r = ProfileRoad.from_csv(p, speed_mps=1.0)
    left, right = r.profile(np.array([-5.0, 0.5, 10.0]))
    np.testing.assert_allclose(left, [0, 0.05, 0.1])
    np.testing.assert_allclose(right, [0, 0, 0.05])
    sl, _ = r.slope(np.array([0.5, 1.5, 5]))
    np.testing.assert_allclose(sl, [0.1, 0, 0])


@pytest.mark.parametrize("text,needle", [
    ("x,left,right\n0,0,0\n", "header"),
    ("x_m,left_m,right_m\n0,0,0\n1,nan,0\n", "finite"),
    ("x_m,left_m,right_m\n0,0,0\n1,abc,0\n", "must be a number"),
    ("x_m,left_m,right_m\n0,0,0\n0,0,0\n", "increase strictly"),
    ("x_m,left_m,right_m\n0,0,0\n1,0\n", "needs 3"),
])
def test_csv_refusals(tmp_path, text, needle):
    p = tmp_path / "r.csv"
    p.write_text(text)
    with pytest.raises(ParameterError, match=needle):
        ProfileRoad.from_csv(p)


def test_step_and_parse():
    r = parse_road("step:height_m=-0.05,length_m=0.5,ramp_m=0.1", speed_mps=5.0)
    assert isinstance(r, StepRoad) and r.speed_mps == 5.0
    left, _ = r.profile(np.array([0.0, 1.2, 2.0]))
    np.testing.assert_allclose(left, [0, -0.05, 0])
    assert isinstance(parse_road("iso8608:B", seed=2), ISO8608Road)
    with pytest.raises(ParameterError, match="road_class"):
        parse_road("iso8608:Z")
    with pytest.raises(ParameterError, match="not a preset"):
        parse_road("nothing")
    with pytest.raises(ParameterError, match="length_m"):
        BumpRoad(0.1, length_m=0)
