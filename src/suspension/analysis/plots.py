"""Figures: the six response panels of the paper's Fig. 3/4, forces, tracking, Bode and PSD plots.

Every figure of the tool draws a controller in one colour, :func:`colour_of` (:data:`CONTROLLER_COLOURS`):
a line labelled with a controller's name gets its colour unless the caller gives another.

matplotlib is imported lazily with the non-interactive Agg backend, so plotting works on a
machine with no screen.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from suspension.exceptions import ParameterError
from suspension.model.params import CORNERS
from suspension.simulation.results import Results

__all__ = ["PANELS", "CONTROLLER_COLOURS", "USER_COLOURS", "LAW_COLOURS", "colour_of", "controller_colours",
           "system_label", "road_title", "config_note", "contact_times", "pyplot", "plot_panels", "plot_forces",
           "plot_lines",
           "plot_tracking", "plot_bode", "plot_psd", "plot_frequency"]

# (title, signal, corner index or None, unit label)
#: The least span of a panel's y-axis per unit: a signal that is zero by symmetry (roll on a bump under
#: both wheels: 1e-11 rad/s² of rounding) reads as a flat line at 0 instead of rounding noise blown up
#: to fill the panel; 0.01 m/s² is below what a seated person perceives (ISO 2631-1: about 0.015 m/s² Wk RMS).
MIN_SPAN = {"m/s²": 0.02, "rad/s²": 0.02, "m": 2e-4}

PANELS = (
    ("(a) FR corner acceleration", "body_accel", 0, "m/s²"),
    ("(b) FR suspension deflection", "deflection", 0, "m"),
    ("(c) FR tyre deflection", "tyre_deflection", 0, "m"),
    ("(d) heave acceleration", "heave_accel", None, "m/s²"),
    ("(e) pitch acceleration", "pitch_accel", None, "rad/s²"),
    ("(f) roll acceleration", "roll_accel", None, "rad/s²"),
)


#: One colour per controller of :data:`suspension.registry.CONTROLLERS`, the same in every figure
#: (matplotlib's tab10 hues; passive, the reference, in dark grey).
CONTROLLER_COLOURS = {
    "passive": "#4d4d4d",
    "fuzzy-hinf": "#d62728",
    "hinf": "#ff7f0e",
    "lqr": "#1f77b4",
    "backstepping": "#2ca02c",
}


#: The colours of controllers of the user's own (a label not in :data:`CONTROLLER_COLOURS`):
#: tab10's and tab20b's other hues, none close to a built-in controller's.
USER_COLOURS = ("#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf", "#393b79", "#843c39", "#7b4173",
                "#637939", "#e7ba52")


def _user_slot(name: str) -> int:
    """A label's place in :data:`USER_COLOURS`: from its SHA-256, so the same in every process and run."""
    import hashlib

    return int.from_bytes(hashlib.sha256(name.encode("utf-8")).digest()[:8], "big") % len(USER_COLOURS)


def colour_of(name: str) -> str:
    """The colour controller ``name`` is drawn in, in every figure of the tool.

    A built-in controller has its own (:data:`CONTROLLER_COLOURS`); any other label (a controller
    of your own, ``compare(cfg, {"mine": ctrl}, ...)``) gets one of :data:`USER_COLOURS`, chosen
    by the label's hash: deterministic, and never a built-in controller's colour.

    Parameters
    ----------
    name : str
        A controller name or label (non-empty).

    Returns
    -------
    str
        A matplotlib colour (``#rrggbb``).

    Raises
    ------
    ParameterError
        A name that is not a non-empty string.

    Examples
    --------
    >>> colour_of("passive"), colour_of("fuzzy-hinf")
    ('#4d4d4d', '#d62728')
    >>> colour_of("skyhook") == colour_of("skyhook") and colour_of("skyhook") not in CONTROLLER_COLOURS.values()
    True
    """
    if not isinstance(name, str) or not name:
        raise ParameterError(f"controller = {name!r}: has no colour; a controller's label is a non-empty string")
    if name in CONTROLLER_COLOURS:
        return CONTROLLER_COLOURS[name]
    return USER_COLOURS[_user_slot(name)]


def controller_colours(names: Sequence[str]) -> dict[str, str]:
    """The colour of each of ``names`` drawn together: :func:`colour_of`, except that two labels of
    your own whose hashes share a colour get different ones (the later label in sorted order moves to
    the next free colour of :data:`USER_COLOURS`), so every line of a figure is told apart.

    Parameters
    ----------
    names : sequence of str
        The labels of one figure (every figure of a comparison draws the same set).

    Returns
    -------
    dict of str to str

    Examples
    --------
    >>> c = controller_colours(["passive", "mine", "yours"])
    >>> c["passive"], len(set(c.values()))
    ('#4d4d4d', 3)
    """
    out = {n: CONTROLLER_COLOURS[n] for n in names if n in CONTROLLER_COLOURS}
    taken: set[int] = set()
    for n in sorted({n for n in names if n not in CONTROLLER_COLOURS}):
        colour_of(n)  # a bad label is refused
        slot = _user_slot(n)
        for k in range(len(USER_COLOURS)):
            if (slot + k) % len(USER_COLOURS) not in taken:
                slot = (slot + k) % len(USER_COLOURS)
                break
        taken.add(slot)
        out[n] = USER_COLOURS[slot]
    return {n: out[n] for n in names}


#: The colour of each inner-loop law in the tracking figures (Fig. 6, ``inner-loop tracking``): the same
#: in every panel, and none a controller's of :data:`CONTROLLER_COLOURS`.
LAW_COLOURS = {"arc": "#17becf", "backstepping": "#8c564b"}


def system_label(name: str, controller: Any = None, inner: str | None = None,
                 design_file: str | Path | None = None) -> str:
    """The legend text of a controller that ran: its name, the design it flies (preset or file) and the inner loop.

    Parameters
    ----------
    name : str
        The controller's name or label (``fuzzy-hinf``, ``paper``, ``mine``).
    controller : object, optional
        The controller object; a design controller carries ``design_preset`` (the preset its
        design was made with).
    inner : str, optional
        The inner loop it ran through (``ideal``, ``arc``, ``backstepping``).
    design_file : str or Path, optional
        The design file it was loaded from (named instead of the preset).

    Returns
    -------
    str
        ``"fuzzy-hinf (design balanced, inner arc)"``, ``"lqr (inner ideal)"``, ``"passive"`` ...

    Examples
    --------
    >>> system_label("lqr", inner="ideal")
    'lqr (inner ideal)'
    >>> class C: design_preset = "paper"
    >>> system_label("fuzzy-hinf", C(), "arc"), system_label("hinf", C(), "arc", design_file="d.json")
    ('fuzzy-hinf (design paper, inner arc)', 'hinf (design file d.json, inner arc)')
    """
    parts = []
    preset = getattr(controller, "design_preset", None)
    if design_file is None:  # a controller made from a file says so (scenario.build_controller)
        design_file = getattr(controller, "design_file", None)
    if design_file is not None and preset is not None:
        parts.append(f"design file {Path(design_file).name}")
    elif preset is not None:
        parts.append(f"design {preset}")
    if inner is not None and name != "passive":  # the passive car has no actuator to loop
        parts.append(f"inner {inner}")
    return f"{name} ({', '.join(parts)})" if parts else name


def road_title(road: Any, label: str | None = None) -> str:
    """A road and its speed as a figure title says them: ``"mild road (0.03 m bump) at 10 m/s"``.

    Parameters
    ----------
    road : Road
        The road (its ``speed_mps`` and :meth:`~suspension.model.road.Road.describe`).
    label : str, optional
        How to name the road (a CLI ``--road`` spec); default its kind and main size.

    Returns
    -------
    str

    Examples
    --------
    >>> from suspension.model.road import preset
    >>> road_title(preset("malevolent"), "malevolent")
    'malevolent road at 10 m/s'
    >>> road_title(preset("mild"))
    'bump 0.03 m high at 10 m/s'

    A random road says its seed (another seed is another road):

    >>> from suspension.model.road import parse_road
    >>> road_title(parse_road("iso8608:C", speed_mps=20.0, seed=3, duration_s=1.0), "iso8608:C")
    'iso8608:C, seed 3 at 20 m/s'
    """
    speed = getattr(road, "speed_mps", None)
    d = road.describe() if hasattr(road, "describe") else {}
    if label is None:
        kind = str(d.get("kind") or type(road).__name__)
        kind = kind.removesuffix("Road").lower() or kind
        if "height_m" in d:
            label = f"{kind} {d['height_m']:g} m high"
        elif "amplitude_m" in d:
            label = f"{kind} {d['amplitude_m']:g} m amplitude"
        elif "road_class" in d:
            label = f"ISO 8608 class {d['road_class']} road"
        else:
            label = str(kind)
    elif ":" not in label and "," not in label and "/" not in label and not label.endswith("road"):
        label = f"{label} road"
    if d.get("seed") is not None and "seed" not in label:
        label += f", seed {d['seed']}"
    return label + (f" at {speed:g} m/s" if speed is not None else "")


def config_note(config_file: str | None) -> str:
    """What a figure title says of the configuration: ``"; config sedan.toml"``, or nothing for the
    defaults (the paper's Table 2 car and actuator).

    Parameters
    ----------
    config_file : str or None
        The ``--config`` file.

    Returns
    -------
    str

    Examples
    --------
    >>> config_note("cars/sedan.toml"), config_note(None)
    ('; config sedan.toml', '')
    """
    from pathlib import Path

    return f"; config {Path(config_file).name}" if config_file else ""


def contact_times(deflection: np.ndarray, rattle_limit_m: float) -> np.ndarray:
    """The sample indices where a bump-stop contact begins: ``|deflection|`` rises past the rattle
    limit (or is past it at the first sample), as ``bumpstop_contacts_<C>`` counts them.

    Parameters
    ----------
    deflection : ndarray
        (T,) suspension deflection (m) of one corner.
    rattle_limit_m : float
        The rattle limit (m).

    Returns
    -------
    ndarray
        Indices into ``deflection``.

    Examples
    --------
    >>> import numpy as np
    >>> contact_times(np.array([0.0, 0.2, 0.2, 0.0, -0.2]), 0.1).tolist()
    [1, 4]
    """
    on = np.abs(np.asarray(deflection, dtype=float)) > rattle_limit_m
    return np.flatnonzero(on & ~np.concatenate([[False], on[:-1]]))


def _line_colour(label: str, colours: Mapping[str, str] | None) -> str | None:
    """The caller's colour for ``label``, else its controller's, else None (matplotlib's cycle)."""
    if colours and label in colours:
        return colours[label]
    return CONTROLLER_COLOURS.get(label)


def pyplot() -> Any:
    """``matplotlib.pyplot`` with the non-interactive Agg backend (imported on first use).

    Returns
    -------
    module
        ``matplotlib.pyplot``; figures are saved, never shown, so no screen is needed.

    Examples
    --------
    >>> plt = pyplot()
    >>> fig, ax = plt.subplots()
    >>> plt.close(fig)
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _wrap(text: str, width: int) -> str:
    """A title broken into lines of at most ``width`` characters (its own line breaks kept)."""
    import textwrap

    return "\n".join(line for para in text.split("\n") for line in (textwrap.wrap(para, width) or [""]))


class _AggFigures:
    """What the figures here take of pyplot, without it: ``subplots`` of a
    :class:`matplotlib.figure.Figure` on an Agg canvas (no pyplot import, no backend selection, no
    figure manager to close: a figure is freed when nothing refers to it)."""

    @staticmethod
    def subplots(nrows: int = 1, ncols: int = 1, *, figsize: tuple[float, float] | None = None, **kwargs: Any):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        fig = Figure(figsize=figsize)
        FigureCanvasAgg(fig)
        return fig, fig.subplots(nrows, ncols, **kwargs)


def _save(fig, path: str | Path) -> None:
    fig.savefig(path, dpi=110)


def plot_panels(runs: Mapping[str, Results], path: str | Path, title: str = "",
                rattle_limit_m: float | None = None, colours: Mapping[str, str] | None = None) -> None:
    """Six panels (Fig. 3/4 layout), one line per labelled run (scenario 0 of each).

    The deflection panel draws the rattle limit (labelled, both signs) and marks where each run's
    FR bump-stop contacts begin (:func:`contact_times`; an ``x`` in the run's colour, the count in
    the legend).

    Parameters
    ----------
    runs : mapping of str to Results
        Label -> run; scenario 0 of each is drawn (:data:`PANELS` says which signals). The label is
        the legend text (:func:`system_label` makes one naming the design and inner loop).
    path : str or Path
        The image file (PNG by its suffix).
    title : str
        Figure title (say the road and speed: :func:`road_title`).
    rattle_limit_m : float, optional
        Draws the rattle limit and the contacts on the deflection panel.
    colours : mapping of str to str, optional
        Label -> colour; a label without one gets its controller's (:func:`controller_colours`).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from suspension.model.params import VehicleParams
    >>> from suspension.model.road import BumpRoad
    >>> from suspension.simulation.engine import simulate
    >>> res = simulate(VehicleParams(), BumpRoad(0.02, start_m=0.0), duration_s=0.05)
    >>> plot_panels({"passive": res}, pathlib.Path(tempfile.mkdtemp()) / "panels.png")
    """
    plt = _AggFigures
    fig = _panels_figure(plt, runs, title, rattle_limit_m, colours)
    _save(fig, path)


def _panels_figure(plt: Any, runs: Mapping[str, Results], title: str, rattle_limit_m: float | None,
                   colours: Mapping[str, str] | None) -> Any:
    """The figure of :func:`plot_panels`, not yet saved (tests read its axes)."""
    colours = {**controller_colours(list(runs)), **(colours or {})}  # every run is a controller's: its colour
    fig, axes = plt.subplots(3, 2, figsize=(11, 9.4), sharex=True)
    for ax, (ptitle, sig, corner, unit) in zip(axes.ravel(), PANELS, strict=True):
        for label, res in runs.items():
            y = res[sig][:, 0] if corner is None else res[sig][:, 0, corner]
            ax.plot(res.time_s, y, label=label, lw=1.2, color=_line_colour(label, colours))
        if sig == "deflection" and rattle_limit_m is not None:
            marks = []
            for s in (1, -1):
                marks.append(ax.axhline(s * rattle_limit_m, color="k", ls=":", lw=0.9,
                                        label=f"rattle limit ±{rattle_limit_m:g} m"))
                ax.annotate(f"rattle limit {s * rattle_limit_m:+g} m", (1.0, s * rattle_limit_m),
                            xycoords=("axes fraction", "data"), xytext=(-3, 2 if s > 0 else -9),
                            textcoords="offset points", ha="right", fontsize=7)
            marks = marks[:1]
            for label, res in runs.items():
                y = res[sig][:, 0, corner]
                idx = contact_times(y, rattle_limit_m)
                if idx.size:
                    name = label.split(" (")[0]
                    marks += ax.plot(res.time_s[idx], y[idx], "x", ms=9, mew=2, color=_line_colour(label, colours),
                                     label=f"{name}: {idx.size} FR bump-stop contact{'s' if idx.size != 1 else ''}")
            if len(marks) == 1:
                marks += ax.plot([], [], "x", color="0.3", label="no FR bump-stop contact")
            # where it covers the fewest points of the traces and contact marks (matplotlib's "best",
            # found when drawn), in two columns so it fits the room the limits above leave
            ax.legend(handles=marks, fontsize=7, loc="best", ncol=2 if len(marks) > 2 else 1, framealpha=0.85)
            span = 1.8 * max(rattle_limit_m, *(float(np.abs(r[sig][:, 0, corner]).max()) for r in runs.values()))
            ax.set_ylim(-span, span)
        ax.set_title(ptitle, fontsize=10)
        ax.set_ylabel(unit)
        ax.grid(alpha=0.3)
        _least_span(ax, MIN_SPAN.get(unit, 0.0))
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    # one legend of the runs for the figure, under the title: long labels never cover a trace
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=min(3, len(labels)), fontsize=8,
               bbox_to_anchor=(0.5, 0.955 if title else 0.995), frameon=False)
    fig.suptitle(_wrap(title, 110), fontsize=11)
    # the margins tight_layout finds for this grid (with room for wider tick labels), set directly:
    # tight_layout measured every text of the figure, a third of the figure's time
    rows = -(-len(labels) // 3)
    fig.subplots_adjust(left=0.095, right=0.985, bottom=0.06, top=(0.925 if title else 0.965) - 0.022 * rows,
                        wspace=0.24, hspace=0.22)
    return fig


def _least_span(ax: Any, span: float) -> None:
    """Widen ``ax``'s y-range to ``span`` about its middle where the data span less (:data:`MIN_SPAN`)."""
    lo, hi = ax.get_ylim()
    if hi - lo < span:
        mid = 0.5 * (lo + hi)
        ax.set_ylim(mid - 0.5 * span, mid + 0.5 * span)


def plot_forces(runs_by_road: Mapping[str, Mapping[str, Results]], path: str | Path,
                colours: Mapping[str, str] | None = None, title: str = "") -> None:
    """Actuator force at every corner; one column per road, one line per system.

    Parameters
    ----------
    runs_by_road : mapping of str to mapping of str to Results
        Road label (its column's heading: say the speed) -> (system label -> run); scenario 0 of each is drawn.
    path : str or Path
        The image file.
    colours : mapping of str to str, optional
        System label -> colour; a label without one that is a controller's name gets :func:`colour_of`.
    title : str
        Figure title.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from suspension.model.params import VehicleParams
    >>> from suspension.model.road import BumpRoad
    >>> from suspension.simulation.engine import simulate
    >>> res = simulate(VehicleParams(), BumpRoad(0.02, start_m=0.0), duration_s=0.05)
    >>> plot_forces({"bump": {"passive": res}}, pathlib.Path(tempfile.mkdtemp()) / "forces.png", title="forces")
    """
    plt = _AggFigures
    roads = list(runs_by_road)
    fig, axes = plt.subplots(4, len(roads), figsize=(6.5 * len(roads), 9.5), sharex=True, squeeze=False)
    for j, road in enumerate(roads):
        for c, corner in enumerate(CORNERS):
            ax = axes[c, j]
            for label, res in runs_by_road[road].items():
                ax.plot(res.time_s, res["force"][:, 0, c] / 1000, label=label, lw=1.1,
                        color=_line_colour(label, colours))
            ax.set_title(f"{road}: {corner} actuator force", fontsize=10)
            ax.set_ylabel("kN")
            ax.grid(alpha=0.3)
        axes[-1, j].set_xlabel("time (s)")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=min(3, len(labels)), fontsize=8, frameon=False,
               bbox_to_anchor=(0.5, 0.96 if title else 1.0))
    fig.suptitle(title, fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.92 if title else 0.95))
    _save(fig, path)


def plot_lines(t: np.ndarray, series: Sequence[Mapping[str, np.ndarray]], titles: Sequence[str],
               ylabel: str, path: str | Path) -> None:
    """Stacked panels, each with labelled lines over ``t``.

    Parameters
    ----------
    t : ndarray
        The shared abscissa (s).
    series : sequence of mappings of str to ndarray
        One mapping (label -> values over ``t``) per panel.
    titles : sequence of str
        One title per panel.
    ylabel : str
        The unit of every panel.
    path : str or Path
        The image file.

    Raises
    ------
    ValueError
        ``titles`` and ``series`` of different lengths.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import numpy as np
    >>> t = np.linspace(0.0, 1.0, 50)
    >>> plot_lines(t, [{"sin": np.sin(t)}], ["a sine"], "m", pathlib.Path(tempfile.mkdtemp()) / "l.png")
    """
    plt = _AggFigures
    fig, axes = plt.subplots(len(series), 1, figsize=(9, 3.2 * len(series)), sharex=True, squeeze=False)
    for ax, lines, title in zip(axes[:, 0], series, titles, strict=True):
        for label, y in lines.items():
            ax.plot(t, y, label=label, lw=1.1)
        ax.set_title(title, fontsize=10)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[-1, 0].set_xlabel("time (s)")
    fig.tight_layout()
    _save(fig, path)


def plot_tracking(t: np.ndarray, desired: np.ndarray, actual: Mapping[str, np.ndarray], path: str | Path,
                  title: str = "", tracked: Mapping[str, np.ndarray] | None = None, corner: str = "FR") -> list[str]:
    """Force tracking of inner-loop laws (the paper's Fig. 6): the desired force, then each law's
    tracking difference, desired minus actual force (N), where the curves are told apart.

    The forces themselves coincide to the width of a line, so they are one panel (the desired
    force); the differences are the result. Each law keeps its colour (:data:`LAW_COLOURS`) in
    every panel, and its legend gives the RMS of the trace.

    Parameters
    ----------
    t : ndarray
        (T,) time (s).
    desired : ndarray
        (T,) the desired force the outer loop commands (N).
    actual : mapping of str to ndarray
        Law (``arc``, ``backstepping``) -> (T,) the actual force (N).
    path : str or Path
        The image file.
    title : str
        Figure title (say the outer loop, its design, the road and speed, theta).
    tracked : mapping of str to ndarray, optional
        Law -> (T,) the command the inner loop tracks when it is not the desired force (the
        sampled command path's filter output): a panel of ``tracked - actual`` comes first.
    corner : str
        The corner the forces are of (for the titles).

    Returns
    -------
    list of str
        The panels' titles.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import numpy as np
    >>> t = np.linspace(0.0, 1.0, 50)
    >>> plot_tracking(t, np.sin(t), {"arc": np.sin(t) - 0.01}, pathlib.Path(tempfile.mkdtemp()) / "t.png")[1]
    '(b) desired minus actual FR force'
    """
    plt = _AggFigures
    n = 2 + (tracked is not None)
    fig, axes = plt.subplots(n, 1, figsize=(10, 2.9 * n + 0.8), sharex=True, squeeze=False)
    axes = axes[:, 0]
    titles = [f"(a) desired {corner} force (the outer loop's command; each law's actual force lies on it)"]
    axes[0].plot(t, desired, color="k", lw=1.2, label="desired force")
    panels: list[tuple[str, Mapping[str, np.ndarray]]] = []
    if tracked is not None:
        panels.append((f"(b) tracked command minus actual {corner} force (the command the inner loop tracks:"
                       " the command filter's output)", tracked))
        panels.append((f"(c) desired minus actual {corner} force (the command filter's lag included)",
                       {law: desired for law in actual}))
    else:
        panels.append((f"(b) desired minus actual {corner} force", {law: desired for law in actual}))
    for ax, (ptitle, ref) in zip(axes[1:], panels, strict=True):
        for law, f in actual.items():
            e = np.asarray(ref[law], dtype=float) - np.asarray(f, dtype=float)
            rms = float(np.sqrt(np.mean(e ** 2)))
            ax.plot(t, e, lw=1.2, color=LAW_COLOURS.get(law), label=f"{law} (RMS at {corner} {rms:.3g} N)")
        ax.axhline(0.0, color="0.6", lw=0.7)
        titles.append(ptitle)
    for ax, ptitle in zip(axes, titles, strict=True):
        ax.set_title(ptitle, fontsize=9.5)
        ax.set_ylabel("N")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(_wrap(title, 105), fontsize=10.5)
    fig.tight_layout()
    _save(fig, path)
    return titles


#: Line style and marker of each sprung mass of a Bode plot, in order (so no curve hides another).
_MASS_STYLES = (("-", "o", 2.4), ("--", "s", 1.4), (":", "^", 1.4), ("-.", "D", 1.4))


def plot_bode(freq_hz: np.ndarray, curves: Mapping[str, tuple[np.ndarray, np.ndarray]],
              path: str | Path, title: str = "", band_db: float | None = 1.0) -> None:
    """Magnitude (dB) and phase (deg) against frequency for each labelled (mag_db, phase_deg).

    A label ``"<group>, <variant>"`` (``"m = 1300 kg, valve lag 2.2 ms"``) draws each group (mass) in
    its own line style and marker, the first one widest underneath, and each variant in its own
    colour: curves that coincide stay visible.

    Parameters
    ----------
    freq_hz : ndarray
        Frequencies (Hz), drawn on a log axis.
    curves : mapping of str to (ndarray, ndarray)
        Label -> (magnitude in dB, phase in degrees) at ``freq_hz``.
    path : str or Path
        The image file.
    title : str
        Title of the magnitude panel.
    band_db : float or None
        Draws and labels the ``±band_db`` dB lines (None: none).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import numpy as np
    >>> f = np.logspace(-1, 1, 5)
    >>> plot_bode(f, {"flat": (np.zeros(5), np.zeros(5))}, pathlib.Path(tempfile.mkdtemp()) / "b.png")
    """
    plt = _AggFigures
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    groups = list(dict.fromkeys(k.split(", ", 1)[0] for k in curves))
    variants = list(dict.fromkeys(k.split(", ", 1)[1] if ", " in k else "" for k in curves))
    palette = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b")
    every = max(1, len(freq_hz) // 14)
    for label, (mag, ph) in curves.items():
        g, _, v = label.partition(", ")
        ls, mk, lw = _MASS_STYLES[groups.index(g) % len(_MASS_STYLES)]
        kw = dict(ls=ls, marker=mk, lw=lw, ms=4.5 if lw > 2 else 3.5, markevery=every, mfc="none" if lw > 2 else None,
                  color=palette[variants.index(v) % len(palette)], label=label,
                  zorder=2 + groups.index(g))
        a1.semilogx(freq_hz, mag, **kw)
        a2.semilogx(freq_hz, ph, **kw)
    if band_db is not None:
        for y in (band_db, -band_db):
            a1.axhline(y, color="k", ls=(0, (1, 2)), lw=0.9,
                       label=f"±{band_db:g} dB (the tracking band)" if y > 0 else None)
            a1.annotate(f"{y:+g} dB", (1.0, y), xycoords=("axes fraction", "data"), xytext=(-3, 2 if y > 0 else -9),
                        textcoords="offset points", ha="right", fontsize=8)
        lo, hi = a1.get_ylim()
        a1.set_ylim(min(lo, -1.6 * band_db), max(hi, 1.6 * band_db))
    a1.set_ylabel("magnitude (dB)")
    a2.set_ylabel("phase (deg)")
    a2.set_xlabel("frequency (Hz)")
    for ax in (a1, a2):
        ax.grid(alpha=0.3, which="both")
    a1.legend(fontsize=8, loc="lower left")
    a1.set_title(_wrap(title, 100), fontsize=10)
    fig.tight_layout()
    _save(fig, path)


def plot_psd(freq_hz: np.ndarray, curves: Mapping[str, np.ndarray], path: str | Path, title: str = "",
             weighting: np.ndarray | None = None, colours: Mapping[str, str] | None = None,
             fmin_hz: float = 0.2, fmax_hz: float = 50.0) -> None:
    """Power spectral densities on log-log axes, with a frequency weighting's gain on a second axis.

    Parameters
    ----------
    freq_hz : ndarray
        Frequencies (Hz) of every curve; those in ``[fmin_hz, fmax_hz]`` are drawn.
    curves : mapping of str to ndarray
        Label -> PSD ((m/s²)²/Hz) at ``freq_hz``.
    path : str or Path
        The image file.
    title : str
        Figure title.
    weighting : ndarray, optional
        The ISO 2631-1 Wk gain (-) at ``freq_hz``, drawn dashed on the right-hand axis.
    colours : mapping of str to str, optional
        Label -> colour; a label without one that is a controller's name gets :func:`colour_of`.
    fmin_hz, fmax_hz : float
        The drawn band (Hz).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import numpy as np
    >>> f = np.linspace(0.0, 100.0, 401)
    >>> plot_psd(f, {"passive": 1.0 / (1.0 + f ** 2)}, pathlib.Path(tempfile.mkdtemp()) / "psd.png",
    ...          weighting=np.ones_like(f))
    """
    plt = _AggFigures
    f = np.asarray(freq_hz, dtype=float)
    band = (f >= fmin_hz) & (f <= fmax_hz) & (f > 0)
    fig, ax = plt.subplots(figsize=(9, 5.5))
    for label, p in curves.items():
        ax.loglog(f[band], np.asarray(p, dtype=float)[band], label=label, lw=1.2, color=_line_colour(label, colours))
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("PSD ((m/s²)²/Hz)")
    ax.grid(alpha=0.3, which="both")
    handles, labels = ax.get_legend_handles_labels()
    if weighting is not None:
        ax2 = ax.twinx()
        (wl,) = ax2.loglog(f[band], np.asarray(weighting, dtype=float)[band], "k--", lw=1.0,
                           label="ISO 2631-1 Wk gain (right axis)")
        ax2.set_ylabel("Wk gain (-)")
        handles, labels = handles + [wl], labels + [wl.get_label()]
    ax.legend(handles, labels, fontsize=8, loc="lower left")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    _save(fig, path)


def _rule_roles(rules: np.ndarray | None, n_loops: int) -> list[str]:
    """Each loop's role in a frequency figure: ``comfort`` (every lambda = 1), ``clearance`` (every
    lambda = 0), ``rule`` (the other rules of a fuzzy design) or ``loop`` (a single loop)."""
    if rules is None or n_loops <= 1:
        return ["loop"] * n_loops
    n_clear = (np.asarray(rules) == 0).sum(axis=1).astype(int)
    return ["comfort" if k == 0 else "clearance" if k == 4 else "rule" for k in n_clear]


def plot_frequency(response: Any, path: str | Path, reference: Any = None,
                   modes: Sequence[Mapping[str, Any]] = (), title: str = "", output: str | None = None,
                   labels: Mapping[str, str] | None = None) -> None:
    """Magnitude (dB) against frequency (log axis) of one or several
    :class:`~suspension.analysis.frequency.FrequencyResponse`, overlaid in one figure.

    One panel per output (rows: body acceleration, deflection, tyre deflection; columns: FR, FL,
    RR, RL), or with ``output`` that output alone, magnitude and phase. Every controller has one
    colour (:func:`controller_colours`) in every panel. A fuzzy design's rules are drawn in its
    colour: the comfort rule (lambda = 1 at every corner) wide and solid, the all-clearance rule
    (lambda = 0 at every corner) dashed, the other rules thin and pale.

    Parameters
    ----------
    response : FrequencyResponse or mapping of str to FrequencyResponse
        The loops to draw: one response, or controller name -> its response (on one grid).
    path : str or Path
        The image file.
    reference : FrequencyResponse, optional
        Drawn dashed in passive's colour (the passive car), unless passive is among ``response``.
    modes : sequence of mapping
        Rows of :func:`suspension.model.plant.modes` (``frequency_hz``, ``label``): body modes are
        marked by grey dotted lines, wheel-hop modes by brown dash-dotted ones.
    title : str
        Figure title.
    output : str, optional
        One name of :data:`~suspension.analysis.frequency.OUTPUTS` to draw alone.
    labels : mapping of str to str, optional
        Controller name -> its legend text (default the name; :func:`system_label`).

    Raises
    ------
    ParameterError
        ``output`` not an output name.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from suspension.analysis.frequency import frequency_response
    >>> from suspension.model.plant import modes
    >>> fr = frequency_response(None, fmin_hz=0.5, fmax_hz=20.0, points=20)
    >>> plot_frequency(fr, pathlib.Path(tempfile.mkdtemp()) / "f.png", modes=modes())
    """
    plt = _AggFigures
    fig = _frequency_figure(plt, response, reference, modes, title, output, labels)
    _save(fig, path)


def _frequency_figure(plt: Any, response: Any, reference: Any, modes: Sequence[Mapping[str, Any]], title: str,
                      output: str | None, labels: Mapping[str, str] | None) -> Any:
    """The figure of :func:`plot_frequency`, not yet saved."""
    from suspension.analysis.frequency import OUTPUTS, SIGNALS, UNITS

    responses = dict(response) if isinstance(response, Mapping) else {
        response.loops[0] if len(response.loops) == 1 else "design": response}
    if output is not None and output not in OUTPUTS:
        raise ParameterError(f"--output = {output!r}: not an output; allowed: {', '.join(OUTPUTS)}")
    if reference is not None and "passive" not in responses:
        responses = {**responses, "passive": reference}
        ref_name = "passive"
    else:
        ref_name = None
    labels = dict(labels or {})
    if ref_name is not None:
        labels.setdefault("passive", "passive (reference)")
    colours = controller_colours(list(responses))
    if output is None:
        fig, axes = plt.subplots(3, 4, figsize=(15, 10), sharex=True)
        cells = [(axes[r, c], r * 4 + c, f"{sig.replace('_', ' ')} {corner}", UNITS[sig], c == 0)
                 for r, sig in enumerate(SIGNALS) for c, corner in enumerate(CORNERS)]
        phase_ax = None
    else:
        fig, (ax_m, phase_ax) = plt.subplots(2, 1, figsize=(10, 7.5), sharex=True)
        k = OUTPUTS.index(output)
        cells = [(ax_m, k, output.replace("_", " "), UNITS[output.rsplit("_", 1)[0]], True)]
    body = [m for m in modes if not str(m["label"]).startswith("wheel hop")]
    wheel = [m for m in modes if str(m["label"]).startswith("wheel hop")]

    def db(x):
        with np.errstate(divide="ignore"):
            return 20 * np.log10(x)

    def styles(name: str, fr: Any) -> list[tuple[int, dict[str, Any]]]:
        text = labels.get(name, name)
        roles = _rule_roles(fr.rules, len(fr.loops))
        n_other = roles.count("rule")
        # the whole-car rule form gives every rule but the comfort one the clearance gain: their curves
        # are the all-clearance rule's, drawn once (pale copies under the dashed line made it look solid)
        clear = [j for j, r in enumerate(roles) if r == "clearance"]
        same = bool(clear) and n_other > 0 and all(
            np.allclose(fr.magnitude[j], fr.magnitude[clear[0]], rtol=1e-9, atol=0.0)
            for j, r in enumerate(roles) if r == "rule")
        out, said = [], set()
        for j, role in enumerate(roles):
            kw: dict[str, Any] = {"color": colours[name]}
            if role == "loop":
                kw.update(lw=1.3, ls="--" if name == ref_name else "-", label=text)
            elif role == "comfort":
                kw.update(lw=2.4, label=f"{text}: comfort rule {j + 1} (λ = 1 at every corner)", zorder=4)
            elif role == "clearance":
                also = f" and the other {n_other} rules (the same gain)" if same else ""
                kw.update(lw=1.6, ls="--", label=f"{text}: all-clearance rule {j + 1} (λ = 0 at every corner){also}",
                          zorder=3)
            elif same:
                continue
            else:
                kw.update(lw=0.7, alpha=0.35, label=None if "rule" in said else f"{text}: the other {n_other} rules")
                said.add("rule")
            out.append((j, kw))
        return out

    drawn = {name: styles(name, fr) for name, fr in responses.items()}
    for ax, k, ptitle, unit, first_col in cells:
        for name, fr in responses.items():
            for j, kw in drawn[name]:
                ax.semilogx(fr.frequency_hz, db(fr.magnitude[j, :, k]), **kw)
                if phase_ax is not None:
                    phase_ax.semilogx(fr.frequency_hz, fr.phase_deg[j, :, k], **{**kw, "label": None})
        for group, style, colour, name in ((body, ":", "0.45", "body modes"),
                                           (wheel, "-.", "tab:brown", "wheel-hop modes")):
            for i, m in enumerate(group):
                for a in (ax,) if phase_ax is None else (ax, phase_ax):
                    a.axvline(m["frequency_hz"], ls=style, color=colour, lw=0.8,
                              label=name if i == 0 and a is ax else None)
        ax.set_title(ptitle, fontsize=9 if phase_ax is None else 10.5)
        ax.grid(alpha=0.3)
        if first_col:
            ax.set_ylabel(f"dB re 1 {unit}")
    if phase_ax is not None:
        phase_ax.set_ylabel("phase (deg)")
        phase_ax.grid(alpha=0.3)
        phase_ax.set_xlabel("frequency (Hz)")
    else:
        for ax in axes[-1]:
            ax.set_xlabel("frequency (Hz)")
    handles, texts = cells[0][0].get_legend_handles_labels()
    marks = ", ".join(f"{m['label']} {m['frequency_hz']:.2f} Hz" for m in body)
    input_corner = next(iter(responses.values())).input_corner
    fig.suptitle(f"{title}\nroad displacement at {input_corner} only" + (f"; {marks}" if marks else ""),
                 fontsize=10.5)
    ncol = min(3 if phase_ax is None else 2, len(texts))
    fig.legend(handles, texts, loc="lower center", ncol=ncol, fontsize=8, frameon=False)
    rows = -(-len(texts) // ncol)
    # no tight_layout: twelve log axes make it draw the figure twice more
    fig.subplots_adjust(left=0.06 if phase_ax is None else 0.1, right=0.99, top=0.9 if phase_ax is None else 0.87,
                        bottom=0.07 + 0.025 * rows + (0.02 if phase_ax is not None else 0.0),
                        hspace=0.25, wspace=0.2)
    return fig
