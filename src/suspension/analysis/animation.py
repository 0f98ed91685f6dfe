"""An animation of one run for the eye: the body and wheels over the road, seen from the side and
from behind, with the rattle limits marked so a bump-stop hit shows.

Lengths along the car and across it are to scale (the vehicle's ``a_m``, ``b_m``, ``c_m``, ``d_m``);
every vertical motion (road, wheel, body) is multiplied by one exaggeration factor, written on the
figure. Each corner is drawn from the recorded corner signals alone: the wheel centre at
``z_u = tyre_deflection + road`` and the body corner at ``y_s = deflection + z_u``, so the drawn
wheel-to-body distance is ``BODY_CLEARANCE_M + k * deflection``. Two tick marks per corner sit at
``BODY_CLEARANCE_M +/- k * rattle_limit_m`` above the wheel centre: the body corner crosses one
exactly when the deflection passes the rattle limit, and the ticks turn red while it does.

Four panels: the left side (FL, RL) and the right side (FR, RR), front to the right; the rear axle
(RL, RR) and the front axle (FL, FR), both seen from behind (left wheel on the left).
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from suspension.exceptions import MissingDependencyError, ParameterError
from suspension.model.params import CORNERS, VehicleParams
from suspension.model.road import Road
from suspension.simulation.results import Results
from suspension.validation import check_number

__all__ = ["ANIMATION_FORMATS", "WHEEL_RADIUS_M", "BODY_CLEARANCE_M", "BODY_HEIGHT_M", "CarAnimation",
           "auto_exaggeration", "check_animation_format", "check_animation_length", "animate", "MAX_FRAMES",
           "MAX_EXAGGERATION"]

#: The largest exaggeration a user may ask for: 1 mm of motion then draws as 1 m, beyond any
#: figure's height (the automatic choice is 1 to 100).
MAX_EXAGGERATION = 1000.0

ANIMATION_FORMATS: tuple[str, ...] = ("gif", "mp4")  # gif: Pillow (always there); mp4: needs ffmpeg
#: The longest animation drawn: 3000 frames, 2 min at 25 frames/s (about 5 min of CPU and 40 MB of
#: GIF at 0.1 s and 14 kB a frame); a longer run's animation is refused before the run.
MAX_FRAMES = 3000
WHEEL_RADIUS_M = 0.3  # drawn wheel radius (a picture's size, not a model parameter)
BODY_CLEARANCE_M = 0.35  # drawn static distance wheel centre -> body corner
BODY_HEIGHT_M = 0.45  # drawn height of the body box
OVERHANG_M = 0.7  # drawn body beyond each axle
_NICE = (1.0, 2.0, 3.0, 5.0, 10.0, 20.0, 30.0, 50.0, 100.0)
_ORDER = {c: j for j, c in enumerate(CORNERS)}
#: The title's longest line (characters) in the 8 in wide frame at 9 pt.
TITLE_CHARS = 95
# (title, corners (first drawn left), their horizontal positions from the vehicle, kind)
_VIEWS = (("left side (FL, RL), front to the right", ("RL", "FL"), "side"),
          ("rear axle from behind (RL, RR)", ("RL", "RR"), "axle"),
          ("right side (FR, RR), front to the right", ("RR", "FR"), "side"),
          ("front axle from behind (FL, FR)", ("FL", "FR"), "axle"))


def auto_exaggeration(res: Results, vehicle: VehicleParams, i: int = 0, target_m: float = 0.25) -> float:
    """The exaggeration factor :func:`animate` uses by default: the largest of 1, 2, 3, 5, 10, 20, 30,
    50, 100 that draws the run's largest vertical motion within ``target_m`` and keeps the rattle
    ticks within the drawn clearance (``k * rattle_limit_m <= 0.8 * BODY_CLEARANCE_M``); at least 1.

    Parameters
    ----------
    res : Results
        The run (``deflection``, ``tyre_deflection``, ``road`` recorded).
    vehicle : VehicleParams
        Its vehicle (the rattle limit).
    i : int
        The scenario.
    target_m : float
        The drawn size (m) of the largest motion.

    Returns
    -------
    float
        The factor.

    Examples
    --------
    >>> import numpy as np
    >>> from suspension.model.params import VehicleParams
    >>> z = np.zeros((3, 1, 4))
    >>> res = Results(np.arange(3) * 1e-3, {"deflection": z, "tyre_deflection": z, "road": z + 0.01},
    ...               {"deflection": "m", "tyre_deflection": "m", "road": "m"}, ["a"])
    >>> auto_exaggeration(res, VehicleParams())  # 20 x 0.01 m would fit 0.25 m; the rattle ticks cap it
    3.0
    """
    wheel, body, road, defl = _corner_motion(res, i)
    peak = max(float(np.max(np.abs(a))) for a in (wheel, body, road, defl))
    cap = 0.8 * BODY_CLEARANCE_M / vehicle.rattle_limit_m
    fits = [k for k in _NICE if k * peak <= target_m and k <= cap]
    return max(fits) if fits else 1.0


def _corner_motion(res: Results, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Wheel centre, body corner, road height and deflection (m), each (T, 4), of scenario ``i``."""
    res.check(i)
    road = np.asarray(res["road"][:, i], dtype=float)
    defl = np.asarray(res["deflection"][:, i], dtype=float)
    wheel = np.asarray(res["tyre_deflection"][:, i], dtype=float) + road
    return wheel, wheel + defl, road, defl


def check_animation_length(duration_s: float, fps: float = 25.0, option: str = "--animate") -> int:
    """Refuse an animation of more than :data:`MAX_FRAMES` frames, before the run.

    Parameters
    ----------
    duration_s : float
        The simulated time (s).
    fps : float
        Frames per simulated second.
    option : str
        The name the message gives the request.

    Returns
    -------
    int
        The number of frames.

    Raises
    ------
    ParameterError
        Naming the frames, what they would cost and the longest run that may be animated.

    Examples
    --------
    >>> check_animation_length(3.0)
    76
    >>> check_animation_length(1000.0)
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: --animate with a 1000 s run: 25001 frames (about 42 min of CPU, ...
    """
    n = int(math.floor(duration_s * fps + 1e-9)) + 1
    if n > MAX_FRAMES:
        raise ParameterError(f"{option} with a {duration_s:g} s run: {n} frames (about {n * 0.1 / 60:.0f} min of CPU,"
                             f" {n * 14e3 / 1e6:.0f} MB of GIF); at most {MAX_FRAMES} frames, a run of"
                             f" {(MAX_FRAMES - 1) / fps:g} s: animate a shorter --duration")
    return n


def check_animation_format(fmt: str, option: str = "--animate") -> str:
    """Refuse an animation format that cannot be written here, before any work.

    Parameters
    ----------
    fmt : str
        ``"gif"`` (Pillow, always available) or ``"mp4"`` (needs the ``ffmpeg`` program).
    option : str
        The name the message gives the value.

    Returns
    -------
    str
        ``fmt``.

    Raises
    ------
    ParameterError
        ``fmt`` is not one of :data:`ANIMATION_FORMATS`.
    MissingDependencyError
        ``mp4`` and no ``ffmpeg`` on the PATH.

    Examples
    --------
    >>> check_animation_format("gif")
    'gif'
    """
    if fmt not in ANIMATION_FORMATS:
        raise ParameterError(f"{option} = {fmt!r}: must be one of {', '.join(ANIMATION_FORMATS)}")
    if fmt == "mp4" and shutil.which("ffmpeg") is None:
        raise MissingDependencyError(f"{option} = 'mp4' needs the ffmpeg program, which is not on the PATH:"
                                     " install ffmpeg (e.g. apt-get install ffmpeg) or use --animate gif")
    return fmt


class CarAnimation:
    """The figure and per-frame drawing of one run (scenario ``i`` of ``res``).

    Parameters
    ----------
    res : Results
        The run; ``deflection``, ``tyre_deflection`` and ``road`` are drawn.
    vehicle : VehicleParams
        Its vehicle: axle and track positions (m) and the rattle limit.
    road : Road
        Its road: the profile drawn under the side views (``profile`` at the distance each point
        of the picture has reached; held level beyond the part the run covers).
    fps : float
        Frames per second of simulated time, > 0 (default 25): frame ``j`` shows the sample
        nearest ``t = j / fps``.
    exaggeration : float, optional
        Factor on every vertical motion, > 0 and <= :data:`MAX_EXAGGERATION`; default
        :func:`auto_exaggeration`.
    i : int
        The scenario.
    title : str
        Figure title (the exaggeration and time are added).

    Attributes
    ----------
    fig : matplotlib Figure
    times_s : ndarray (F,)
        The time of the sample each frame shows (s).
    samples : ndarray (F,) of int
        The sample index each frame shows.
    exaggeration : float
        The vertical factor used.
    views : list of dict
        Per panel (left side, rear axle, right side, front axle): ``kind`` (``"side"`` or
        ``"axle"``), ``corners`` (the two drawn, the left of the picture first), ``pos`` (their
        horizontal positions, m), ``ax`` and its artists: ``road``, ``body`` (the box), and per
        corner ``wheels``, ``struts`` (wheel centre to body corner) and ``ticks`` (the rattle limits).
    time_text : matplotlib Text
        The time stamp, followed by ``BUMP STOP <corners>`` while any corner is past its limit.

    Raises
    ------
    ParameterError
        ``fps`` or ``exaggeration`` not a finite number > 0.
    DivergedError
        The scenario did not run to the end.

    Examples
    --------
    See :func:`animate`; ``CarAnimation(...).draw(j)`` updates the figure to frame ``j``.
    """

    def __init__(self, res: Results, vehicle: VehicleParams, road: Road, *, fps: float = 25.0,
                 exaggeration: float | None = None, i: int = 0, title: str = "") -> None:
        from suspension.analysis.plots import pyplot

        fps = check_number("fps", fps, lo=0.0, whole=True)
        self.exaggeration = auto_exaggeration(res, vehicle, i) if exaggeration is None else \
            check_number("exaggeration", exaggeration, lo=0.0, hi=MAX_EXAGGERATION, whole=True)
        self.wheel, self.body, self.road_under, self.deflection = _corner_motion(res, i)
        t = np.asarray(res.time_s, dtype=float)
        n = int(np.floor((t[-1] - t[0]) * fps + 1e-9)) + 1
        want = t[0] + np.arange(n) / fps
        self.samples = np.clip(np.searchsorted(t, want - 0.5 * (t[1] - t[0] if t.size > 1 else 0.0)),
                               0, t.size - 1)
        self.times_s = t[self.samples]
        self.vehicle, self.road = vehicle, road
        self.limit_m = vehicle.rattle_limit_m
        self._x_end = road.speed_mps * float(t[-1])  # the front axle's last position (m)
        k = self.exaggeration
        plt = pyplot()
        self.fig, axes = plt.subplots(2, 2, figsize=(8.0, 4.6), dpi=80, gridspec_kw={"width_ratios": [2.2, 1]})
        import textwrap

        # wrapped to the frame's width (a long road spec ran off both edges), the clock under the views
        # (at the top it overlapped the title)
        head = f"{title}; vertical motion x{k:g} (lengths to scale)".strip("; ")
        self.fig.suptitle("\n".join(textwrap.wrap(head, TITLE_CHARS)), fontsize=9)
        self.time_text = self.fig.text(0.01, 0.01, "", fontsize=9, va="bottom", family="monospace")
        top = WHEEL_RADIUS_M + BODY_CLEARANCE_M + BODY_HEIGHT_M
        lo = min(-0.05, k * float(np.min(np.minimum(self.road_under, self.wheel - 0.0))) - 0.05)
        hi = top + k * max(float(np.max(self.body)), 0.0) + 0.08
        self.views = []
        for ax, (vtitle, corners, kind) in zip(axes.ravel(), _VIEWS, strict=True):
            pos = [self._position(c, kind) for c in corners]
            ax.set_title(vtitle, fontsize=8)
            ax.set_aspect("equal", adjustable="box")
            width = (OVERHANG_M + 0.5) if kind == "side" else (WHEEL_RADIUS_M + 0.35)
            ax.set_xlim(min(pos) - width, max(pos) + width)
            ax.set_ylim(lo, hi)
            ax.tick_params(labelsize=6)
            ax.set_xlabel("m", fontsize=7, labelpad=1)
            ax.set_ylabel(f"m (motion x{k:g})", fontsize=7, labelpad=1)
            view = {"kind": kind, "corners": corners, "pos": np.array(pos), "ax": ax}
            view["road"], = ax.plot([], [], color="0.35", lw=1.2)
            view["body"], = ax.fill([0, 0], [0, 0], color="tab:blue", alpha=0.35, lw=1.0)
            view["wheels"], view["struts"], view["ticks"] = [], [], []
            theta = np.linspace(0, 2 * np.pi, 33)
            view["circle"] = (WHEEL_RADIUS_M * np.cos(theta), WHEEL_RADIUS_M * np.sin(theta))
            for c, p in zip(corners, pos, strict=True):
                wheel, = ax.plot([], [], color="k", lw=1.2)
                strut, = ax.plot([], [], color="tab:orange", lw=2.0)
                tick, = ax.plot([], [], color="0.5", lw=1.5)
                ax.text(p, 0.45 * WHEEL_RADIUS_M, c, fontsize=6, ha="center", va="center")
                view["wheels"].append(wheel)
                view["struts"].append(strut)
                view["ticks"].append(tick)
            self.views.append(view)
        self.fig.subplots_adjust(left=0.06, right=0.99, bottom=0.09, top=0.86, wspace=0.15, hspace=0.55)

    def _position(self, corner: str, kind: str) -> float:
        v = self.vehicle
        if kind == "side":
            return v.a_m if corner[0] == "F" else -v.b_m
        return -v.d_m if corner[1] == "L" else v.c_m  # from behind: left on the left

    def _profile(self, xs_m: np.ndarray, left: bool, t_s: float) -> np.ndarray:
        """Road height (m) under the side view's points ``xs_m`` (from the centre of gravity) at ``t_s``."""
        wheelbase = self.vehicle.a_m + self.vehicle.b_m
        x = np.clip(self.road.speed_mps * t_s + (xs_m - self.vehicle.a_m), -wheelbase, self._x_end)
        lp, rp = self.road.profile(x)
        return np.asarray(lp if left else rp, dtype=float)

    def geometry(self, j: int) -> dict[str, dict[str, float]]:
        """The drawn heights (m, exaggerated) of frame ``j`` per corner: ``wheel_centre``, ``body``,
        ``road``, ``tick_low``, ``tick_high`` and whether the corner is ``hit`` (past the limit).

        Parameters
        ----------
        j : int
            The frame.

        Returns
        -------
        dict of str to dict of str to float
            Corner -> its drawn heights.
        """
        s, k = self.samples[j], self.exaggeration
        out = {}
        for c in CORNERS:
            n = _ORDER[c]
            centre = WHEEL_RADIUS_M + k * self.wheel[s, n]
            out[c] = {"wheel_centre": centre, "body": WHEEL_RADIUS_M + BODY_CLEARANCE_M + k * self.body[s, n],
                      "road": k * self.road_under[s, n], "tick_low": centre + BODY_CLEARANCE_M - k * self.limit_m,
                      "tick_high": centre + BODY_CLEARANCE_M + k * self.limit_m,
                      "hit": float(abs(self.deflection[s, n]) >= self.limit_m)}
        return out

    def draw(self, j: int) -> list[Any]:
        """Update every artist to frame ``j``.

        Parameters
        ----------
        j : int
            The frame, ``0 <= j < len(times_s)``.

        Returns
        -------
        list of matplotlib artists
            The artists changed.
        """
        g = self.geometry(j)
        k, t = self.exaggeration, float(self.times_s[j])
        hits = [c for c in CORNERS if g[c]["hit"]]
        self.time_text.set_text(f"t = {t:6.3f} s" + (f"  BUMP STOP {' '.join(hits)}" if hits else ""))
        changed: list[Any] = [self.time_text]
        for view in self.views:
            a, b = view["corners"]
            pa, pb = view["pos"]
            za, zb = g[a]["body"], g[b]["body"]
            if view["kind"] == "side":
                left = a[1] == "L"
                xs = np.linspace(*view["ax"].get_xlim(), 120)
                view["road"].set_data(xs, k * self._profile(xs, left, t))
                ext = OVERHANG_M
            else:  # the two road heights under the wheels, joined
                w = WHEEL_RADIUS_M
                view["road"].set_data([pa - w, pa + w, pb - w, pb + w],
                                      [g[a]["road"], g[a]["road"], g[b]["road"], g[b]["road"]])
                ext = 0.1
            # the body's underside is the line through the two corners, extended past them
            slope = (zb - za) / (pb - pa)
            x0, x1 = pa - ext, pb + ext
            z0, z1 = za - slope * ext, zb + slope * ext
            view["body"].set_xy(np.array([[x0, z0], [x1, z1], [x1, z1 + BODY_HEIGHT_M], [x0, z0 + BODY_HEIGHT_M]]))
            changed += [view["road"], view["body"]]
            cx, cz = view["circle"]
            for c, p, wheel, strut, tick in zip(view["corners"], view["pos"], view["wheels"], view["struts"],
                                                view["ticks"], strict=True):
                gc = g[c]
                wheel.set_data(p + cx, gc["wheel_centre"] + cz)
                strut.set_data([p, p], [gc["wheel_centre"], gc["body"]])
                h = 0.09
                tick.set_data([p - h, p + h, np.nan, p - h, p + h],
                              [gc["tick_low"], gc["tick_low"], np.nan, gc["tick_high"], gc["tick_high"]])
                tick.set_color("red" if gc["hit"] else "0.5")
                changed += [wheel, strut, tick]
        return changed

    def _dynamic(self) -> list[Any]:
        """Every artist :meth:`draw` changes."""
        out: list[Any] = [self.time_text]
        for view in self.views:
            out += [view["road"], view["body"], *view["wheels"], *view["struts"], *view["ticks"]]
        return out

    def frames(self) -> list[Any]:
        """Every frame as a PIL image: the still parts drawn once, the moving ones blitted on top.

        Returns
        -------
        list of PIL.Image.Image
            One RGB image per entry of :attr:`times_s`.
        """
        from PIL import Image

        canvas = self.fig.canvas
        dynamic = self._dynamic()
        for art in dynamic:
            art.set_animated(True)
        canvas.draw()
        background = canvas.copy_from_bbox(self.fig.bbox)
        out = []
        for j in range(len(self.times_s)):
            canvas.restore_region(background)
            self.draw(j)
            for art in dynamic:
                self.fig.draw_artist(art)
            out.append(Image.frombuffer("RGBA", canvas.get_width_height(), canvas.buffer_rgba()).convert("RGB"))
        return out

    def save(self, path: str | Path, fmt: str = "gif") -> Path:
        """Write every frame to ``path`` (GIF through Pillow, MP4 through ffmpeg) and close the figure.

        Parameters
        ----------
        path : str or Path
            The file.
        fmt : str
            ``"gif"`` or ``"mp4"`` (:func:`check_animation_format`).

        Returns
        -------
        Path
            ``path``.
        """
        check_animation_format(fmt, "fmt")
        step = float(np.median(np.diff(self.times_s))) if len(self.times_s) > 1 else 1.0
        try:
            if fmt == "gif":
                images = self.frames()
                images[0].save(path, format="GIF", save_all=True, append_images=images[1:],
                               duration=round(1000 * step), loop=0)
            else:
                from matplotlib.animation import FFMpegWriter, FuncAnimation

                anim = FuncAnimation(self.fig, self.draw, frames=len(self.times_s), blit=False, repeat=False)
                anim.save(str(path), writer=FFMpegWriter(fps=round(1.0 / step)))
        finally:
            self.close()
        return Path(path)

    def close(self) -> None:
        """Release the figure."""
        from suspension.analysis.plots import pyplot

        pyplot().close(self.fig)


def animate(res: Results, vehicle: VehicleParams, road: Road, path: str | Path, *, fmt: str = "gif",
            fps: float = 25.0, exaggeration: float | None = None, i: int = 0, title: str = "") -> Path:
    """Write the animation of scenario ``i`` (:class:`CarAnimation`) to ``path``.

    Parameters
    ----------
    res : Results
        The run.
    vehicle : VehicleParams
        Its vehicle.
    road : Road
        Its road.
    path : str or Path
        The file (``animation.gif`` or ``animation.mp4``).
    fmt : str
        ``"gif"`` or ``"mp4"``.
    fps : float
        Frames per simulated second (default 25).
    exaggeration : float, optional
        Vertical factor; default :func:`auto_exaggeration`.
    i : int
        The scenario.
    title : str
        Figure title.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ParameterError
        A bad ``fmt``, ``fps`` or ``exaggeration``.
    MissingDependencyError
        ``mp4`` without ffmpeg.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from suspension.model.params import VehicleParams
    >>> from suspension.model.road import BumpRoad
    >>> from suspension.simulation.engine import simulate
    >>> road = BumpRoad(0.05, start_m=0.0)
    >>> res = simulate(VehicleParams(), road, duration_s=0.04)
    >>> path = animate(res, VehicleParams(), road, pathlib.Path(tempfile.mkdtemp()) / "a.gif", exaggeration=5)
    >>> from PIL import Image
    >>> Image.open(path).n_frames  # t = 0 and 0.04 s
    2
    """
    check_animation_format(fmt, "fmt")
    return CarAnimation(res, vehicle, road, fps=fps, exaggeration=exaggeration, i=i, title=title).save(path, fmt)
