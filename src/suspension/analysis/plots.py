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

__all__ = ["PANELS", "CONTROLLER_COLOURS", "USER_COLOURS", "colour_of", "controller_colours", "pyplot", "plot_panels",
           "plot_forces", "plot_lines",
           "plot_bode", "plot_psd", "plot_frequency"]

# (title, signal, corner index or None, unit label)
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


def _save(fig, path: str | Path) -> None:
    fig.savefig(path, dpi=110)
    pyplot().close(fig)


def plot_panels(runs: Mapping[str, Results], path: str | Path, title: str = "",
                rattle_limit_m: float | None = None, colours: Mapping[str, str] | None = None) -> None:
    """Six panels (Fig. 3/4 layout), one line per labelled run (scenario 0 of each).

    Parameters
    ----------
    runs : mapping of str to Results
        Label -> run; scenario 0 of each is drawn (:data:`PANELS` says which signals).
    path : str or Path
        The image file (PNG by its suffix).
    title : str
        Figure title.
    rattle_limit_m : float, optional
        Draws the rattle limit on the deflection panel.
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
    plt = pyplot()
    colours = {**controller_colours(list(runs)), **(colours or {})}  # every run is a controller's: its colour
    fig, axes = plt.subplots(3, 2, figsize=(11, 9), sharex=True)
    for ax, (ptitle, sig, corner, unit) in zip(axes.ravel(), PANELS, strict=True):
        for label, res in runs.items():
            y = res[sig][:, 0] if corner is None else res[sig][:, 0, corner]
            ax.plot(res.time_s, y, label=label, lw=1.2, color=_line_colour(label, colours))
        if sig == "deflection" and rattle_limit_m is not None:
            for s in (1, -1):
                ax.axhline(s * rattle_limit_m, color="k", ls=":", lw=0.8)
        ax.set_title(ptitle, fontsize=10)
        ax.set_ylabel(unit)
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(title)
    # the margins tight_layout finds for this grid (with room for wider tick labels), set directly:
    # tight_layout measured every text of the figure, a third of the figure's time
    fig.subplots_adjust(left=0.095, right=0.985, bottom=0.065, top=0.925 if title else 0.945, wspace=0.24,
                        hspace=0.2)
    _save(fig, path)


def plot_forces(runs_by_road: Mapping[str, Mapping[str, Results]], path: str | Path,
                colours: Mapping[str, str] | None = None) -> None:
    """Actuator force at every corner; one column per road, one line per system.

    Parameters
    ----------
    runs_by_road : mapping of str to mapping of str to Results
        Road label -> (system label -> run); scenario 0 of each is drawn.
    path : str or Path
        The image file.
    colours : mapping of str to str, optional
        System label -> colour; a label without one that is a controller's name gets :func:`colour_of`.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from suspension.model.params import VehicleParams
    >>> from suspension.model.road import BumpRoad
    >>> from suspension.simulation.engine import simulate
    >>> res = simulate(VehicleParams(), BumpRoad(0.02, start_m=0.0), duration_s=0.05)
    >>> plot_forces({"bump": {"passive": res}}, pathlib.Path(tempfile.mkdtemp()) / "forces.png")
    """
    plt = pyplot()
    roads = list(runs_by_road)
    fig, axes = plt.subplots(4, len(roads), figsize=(6 * len(roads), 9), sharex=True, squeeze=False)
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
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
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
    plt = pyplot()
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


def plot_bode(freq_hz: np.ndarray, curves: Mapping[str, tuple[np.ndarray, np.ndarray]],
              path: str | Path, title: str = "") -> None:
    """Magnitude (dB) and phase (deg) against frequency for each labelled (mag_db, phase_deg).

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

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import numpy as np
    >>> f = np.logspace(-1, 1, 5)
    >>> plot_bode(f, {"flat": (np.zeros(5), np.zeros(5))}, pathlib.Path(tempfile.mkdtemp()) / "b.png")
    """
    plt = pyplot()
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    for label, (mag, ph) in curves.items():
        a1.semilogx(freq_hz, mag, "o-", ms=3, label=label)
        a2.semilogx(freq_hz, ph, "o-", ms=3, label=label)
    for y in (1, -1):
        a1.axhline(y, color="k", ls=":", lw=0.8)
    a1.set_ylabel("magnitude (dB)")
    a2.set_ylabel("phase (deg)")
    a2.set_xlabel("frequency (Hz)")
    for ax in (a1, a2):
        ax.grid(alpha=0.3, which="both")
    a1.legend(fontsize=8)
    a1.set_title(title)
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
    plt = pyplot()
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


def plot_frequency(response: Any, path: str | Path, reference: Any = None,
                   modes: Sequence[Mapping[str, Any]] = (), title: str = "") -> None:
    """Magnitude (dB) against frequency (log axis) of a :class:`~suspension.analysis.frequency.FrequencyResponse`.

    One panel per output (rows: body acceleration, deflection, tyre deflection; columns: FR, FL,
    RR, RL). A single loop is one line; the rules of a fuzzy design are coloured by how many
    corners weight the deflection (lambda = 0): 0 is the comfort rule, 4 the all-clearance rule.

    Parameters
    ----------
    response : FrequencyResponse
        The loops to draw.
    reference : FrequencyResponse, optional
        Drawn dashed in black (the passive car).
    modes : sequence of mapping
        Rows of :func:`suspension.model.plant.modes` (``frequency_hz``, ``label``): body modes are
        marked by grey dotted lines, wheel-hop modes by brown dash-dotted ones.
    path : str or Path
        The image file.
    title : str
        Figure title.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from suspension.analysis.frequency import frequency_response
    >>> from suspension.model.plant import modes
    >>> fr = frequency_response(None, fmin_hz=0.5, fmax_hz=20.0, points=20)
    >>> plot_frequency(fr, pathlib.Path(tempfile.mkdtemp()) / "f.png", modes=modes())
    """
    from suspension.analysis.frequency import SIGNALS, UNITS

    plt = pyplot()
    fig, axes = plt.subplots(3, 4, figsize=(15, 9.5), sharex=True)
    f = response.frequency_hz
    rules = response.rules
    n_loops = len(response.loops)
    if rules is not None and n_loops > 1:
        n_clear = (np.asarray(rules) == 0).sum(axis=1).astype(int)
        cmap = plt.get_cmap("viridis")
        colours = [cmap(k / 4.0) for k in n_clear]
        legends = [f"rules with {k} deflection-weighted corner{'s' if k != 1 else ''}"
                   + (" (comfort)" if k == 0 else " (all clearance)" if k == 4 else "") for k in n_clear]
    else:
        legends = list(response.loops)
        colours = [_line_colour(str(n), None) or f"C{j}" for j, n in enumerate(legends)]  # the controller's colour
    body = [m for m in modes if not str(m["label"]).startswith("wheel hop")]
    wheel = [m for m in modes if str(m["label"]).startswith("wheel hop")]

    def db(x):
        with np.errstate(divide="ignore"):
            return 20 * np.log10(x)

    for r, sig in enumerate(SIGNALS):
        for c, corner in enumerate(CORNERS):
            ax = axes[r, c]
            k = r * 4 + c
            shown: set[str] = set()
            for j in range(n_loops):
                label = legends[j] if legends[j] not in shown else None
                shown.add(legends[j])
                ax.semilogx(f, db(response.magnitude[j, :, k]), color=colours[j], lw=1.0, label=label)
            if reference is not None:
                ax.semilogx(reference.frequency_hz, db(reference.magnitude[0, :, k]), "--", lw=1.2,
                            color=colour_of("passive"), label="passive")
            for group, style, colour, name in ((body, ":", "0.45", "body modes"),
                                               (wheel, "-.", "tab:brown", "wheel-hop modes")):
                for i, m in enumerate(group):
                    ax.axvline(m["frequency_hz"], ls=style, color=colour, lw=0.8, label=name if i == 0 else None)
            ax.set_title(f"{sig.replace('_', ' ')} {corner}", fontsize=9)
            ax.grid(alpha=0.3)
            if c == 0:
                ax.set_ylabel(f"dB re 1 {UNITS[sig]}")
    for ax in axes[-1]:
        ax.set_xlabel("frequency (Hz)")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(4, len(labels)), fontsize=8)
    marks = ", ".join(f"{m['label']} {m['frequency_hz']:.2f} Hz" for m in body)
    fig.suptitle(f"{title}\nroad displacement at {response.input_corner} only"
                 + (f"; {marks}" if marks else ""), fontsize=10)
    fig.subplots_adjust(left=0.06, right=0.99, top=0.91, bottom=0.13, hspace=0.25, wspace=0.2)  # no tight_layout:
    _save(fig, path)  # twelve log axes make it draw the figure twice more
