"""The animation's geometry: what is drawn is the simulated motion, exaggerated by the factor shown;
the rattle-limit ticks turn red exactly on the frames whose deflection passes the limit."""

from __future__ import annotations

import numpy as np
import pytest

from suspension.analysis.animation import (
    BODY_CLEARANCE_M,
    WHEEL_RADIUS_M,
    CarAnimation,
    animate,
    auto_exaggeration,
)
from suspension.model.params import CORNERS, VehicleParams
from suspension.model.road import preset
from suspension.simulation.engine import simulate


@pytest.fixture(scope="module")
def hit_run():
    """The passive car on the 0.12 m bump: it reaches its bump stops (metrics count contacts)."""
    vehicle, road = VehicleParams(), preset("malevolent")
    return vehicle, road, simulate(vehicle, road, duration_s=1.0)


def test_frames_are_25_per_second_at_the_nearest_sample(hit_run):
    vehicle, road, res = hit_run
    anim = CarAnimation(res, vehicle, road, exaggeration=2.0)
    try:
        assert len(anim.times_s) == 26  # t = 0, 0.04, ..., 1.0 s
        np.testing.assert_allclose(anim.times_s, np.arange(26) / 25, atol=0.5e-3)
        np.testing.assert_array_equal(res.time_s[anim.samples], anim.times_s)
    finally:
        anim.close()


def test_drawn_distances_are_the_exaggerated_simulated_motion(hit_run):
    vehicle, road, res = hit_run
    k = 2.0
    anim = CarAnimation(res, vehicle, road, exaggeration=k)
    limit = vehicle.rattle_limit_m
    defl = res["deflection"][:, 0]  # (T, 4), straight from the run
    wheel = res["tyre_deflection"][:, 0] + res["road"][:, 0]
    hit_frames = [j for j, s in enumerate(anim.samples) if np.any(np.abs(defl[s]) >= limit)]
    calm_frames = [j for j, s in enumerate(anim.samples) if np.all(np.abs(defl[s]) < 0.5 * limit)]
    assert hit_frames and calm_frames  # the run shows both
    try:
        for j in (*hit_frames, calm_frames[0]):
            anim.draw(j)
            s = anim.samples[j]
            for view in anim.views:
                for c, strut, tick, wheel_line in zip(view["corners"], view["struts"], view["ticks"],
                                                      view["wheels"], strict=True):
                    n = CORNERS.index(c)
                    _, (z_wheel, z_body) = strut.get_data()
                    # wheel centre to body corner: the static clearance plus k x the simulated deflection
                    assert z_body - z_wheel == pytest.approx(BODY_CLEARANCE_M + k * defl[s, n], abs=1e-12)
                    assert z_wheel == pytest.approx(WHEEL_RADIUS_M + k * wheel[s, n], abs=1e-12)
                    _, wz = wheel_line.get_data()
                    assert (max(wz) + min(wz)) / 2 == pytest.approx(z_wheel, abs=1e-9)  # the circle sits on it
                    _, tz = tick.get_data()
                    lo, hi = tz[0], tz[3]
                    assert (lo - z_wheel, hi - z_wheel) == pytest.approx(
                        (BODY_CLEARANCE_M - k * limit, BODY_CLEARANCE_M + k * limit), abs=1e-12)
                    hit = abs(defl[s, n]) >= limit
                    assert (tick.get_color() == "red") == hit, (j, c)
                    if hit:  # the body corner has crossed the tick it hit
                        assert z_body <= lo if defl[s, n] < 0 else z_body >= hi
                    else:
                        assert lo < z_body < hi
            text = anim.time_text.get_text()
            assert text.startswith(f"t = {anim.times_s[j]:6.3f} s")
            assert ("BUMP STOP" in text) == (j in hit_frames)
    finally:
        anim.close()


def test_side_view_road_is_the_road_profile_under_each_point(hit_run):
    vehicle, road, res = hit_run
    k = 2.0
    anim = CarAnimation(res, vehicle, road, exaggeration=k)
    try:
        j = 10
        anim.draw(j)
        xs, zs = anim.views[0]["road"].get_data()  # the left side
        world = road.speed_mps * anim.times_s[j] + (np.asarray(xs) - vehicle.a_m)
        left, _ = road.profile(world)
        np.testing.assert_allclose(zs, k * left, atol=1e-12)
        assert np.max(zs) > 0.1  # the bump is in view at t = 0.4 s
    finally:
        anim.close()


def test_default_exaggeration_fits_the_ticks_and_is_shown(hit_run, tmp_path):
    from PIL import Image

    vehicle, road, res = hit_run
    k = auto_exaggeration(res, vehicle)
    assert k >= 1 and k * vehicle.rattle_limit_m <= 0.8 * BODY_CLEARANCE_M
    anim = CarAnimation(res, vehicle, road)
    try:
        assert anim.exaggeration == k and f"x{k:g}" in anim.fig.get_suptitle()
    finally:
        anim.close()
    path = animate(res, vehicle, road, tmp_path / "a.gif")
    with Image.open(path) as im:
        assert im.n_frames == 26 and im.size == (640, 368)
        im.seek(0)
        first = np.asarray(im.convert("RGB"))
        im.seek(13)
        assert not np.array_equal(first, np.asarray(im.convert("RGB")))  # it moves


def test_a_long_title_stays_inside_the_frame_and_clear_of_the_clock(hit_run):
    """A long title (a road spec with many keys) is wrapped inside the frame, the clock sits clear of it,
    and every view says its units."""
    vehicle, road, res = hit_run
    long = ("fuzzy-hinf (design balanced, inner arc) on step:height_m=-0.05,start_m=1,length_m=0.6,ramp_m=0.1,"
            "side=right at 15 m/s; config my-light-truck.toml")
    anim = CarAnimation(res, vehicle, road, exaggeration=2.0, title=long)
    try:
        anim.fig.canvas.draw()
        r = anim.fig.canvas.get_renderer()
        frame = anim.fig.bbox
        title = anim.fig._suptitle.get_window_extent(r)
        assert frame.x0 <= title.x0 and title.x1 <= frame.x1  # not cut off at either end
        anim.time_text.set_text("t =  0.480 s  BUMP STOP FR FL")
        assert not anim.time_text.get_window_extent(r).overlaps(title)
        assert all(ax.get_ylabel().startswith("m") and ax.get_xlabel() == "m" for ax in anim.fig.axes)
    finally:
        anim.close()
