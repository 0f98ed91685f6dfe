"""The comfort/clearance trade-off: what each controller family buys on the mild and the malevolent bump.

Every system runs with the ARC hydraulic inner loop on Table 2's car. A point is (RMS FR body
acceleration on the mild bump, peak |deflection| / rattle limit over the four corners on the
malevolent bump), with the malevolent bump's bump-stop contacts. The families:

- ``passive``;
- ``lqr``: the LQR gain of :func:`~suspension.controllers.statefbk.lqr_gain` with its deflection
  reference swept (:data:`LQR_DEFLECTION_REFS_M`; the smaller, the more deflection is weighted);
- ``hinf + strut``: the single-rule H-infinity gain (the comfort rule of the ``clearance`` design,
  Table 3's LMIs on one rule) plus the clearance rule's strut spring and damper scaled by a factor
  (:data:`STRUT_FACTORS`): the single linear gains of that design's own family, its deflection
  weight swept. Factor 0 is its ``hinf``; factor 1 is its clearance gain alone;
- ``backstepping``;
- the 16-rule T-S fuzzy designs: the ``paper`` preset (per-rule gains, one Lyapunov matrix), the
  paper's own per-rule-Q form (the blend not certified), ``physical``, ``clearance`` and the default
  (``balanced``; any design given).

The goal (:data:`COMFORT_MAX_MPS2`, :data:`CLEARANCE_MAX`) is the product's: comfort on the mild
bump and clearance on the malevolent one at once.
"""

from __future__ import annotations

import textwrap
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from suspension.controllers.backstepping import BacksteppingController
from suspension.controllers.base import PassiveController
from suspension.controllers.pdc import PDCController
from suspension.controllers.statefbk import lqr_gain
from suspension.design import DesignCache
from suspension.design.solve import clearance_gain
from suspension.design.spec import preset_spec
from suspension.model.params import CORNERS, Config
from suspension.model.road import preset
from suspension.registry import controller_from_design, design_for, make_inner
from suspension.simulation.engine import simulate
from suspension.simulation.metrics import metrics

__all__ = ["tradeoff", "plot_tradeoff", "per_rule_paper_design", "LQR_DEFLECTION_REFS_M", "STRUT_FACTORS",
           "COMFORT_MAX_MPS2",
           "CLEARANCE_MAX"]

#: The LQR family: deflection references (m) of the cost; 0.01 m is the tool's ``lqr``.
LQR_DEFLECTION_REFS_M = (0.001, 0.002, 0.005, 0.01, 0.02)
#: The single-gain family: multiples of the default design's clearance strut added to its comfort gain.
STRUT_FACTORS = (0.0, 0.25, 0.5, 1.0)
#: Comfort: RMS FR body acceleration on the mild bump at most this (m/s^2; passive: about 0.49).
COMFORT_MAX_MPS2 = 0.10
#: Clearance: peak |deflection| / rattle limit on the malevolent bump at most this, with no contact.
CLEARANCE_MAX = 0.95


def _systems(cfg: Config, cache: DesignCache, design_path: str | Path | None, quick: bool):
    """(system, family, parameter, certificate text, controller) of every point."""
    flim = cfg.actuator.force_limit_n
    out: list[tuple[str, str, str, str, Any]] = [("passive", "passive", "", "-", PassiveController())]
    for ref in LQR_DEFLECTION_REFS_M[::4] if quick else LQR_DEFLECTION_REFS_M:
        K = lqr_gain(cfg.vehicle, {**cfg.lqr.weights(), "deflection_ref_m": ref})  # the config's weights, swept
        out.append((f"lqr, deflection ref {ref:g} m", "lqr", f"{ref:g} m", "linear gain",
                    PDCController(K[None], None, flim, rules=np.ones((1, 4)), name="lqr")))
    hinf = design_for("hinf", cfg, preset="clearance", cache=cache)  # Table 3's comfort rule alone
    default = design_for("fuzzy-hinf", cfg, design_path=design_path, cache=cache)
    spec = default.spec if default.spec.rule_form == "two-gain" else preset_spec(
        "clearance", cfg.vehicle, flim, actuator=cfg.actuator, arc=cfg.arc)
    strut = clearance_gain(hinf.realization, spec)
    for f in STRUT_FACTORS[::3] if quick else STRUT_FACTORS:
        K = hinf.gains[0] + f * strut
        out.append((f"hinf + {f:g} x strut", "hinf + strut", f"{f:g}",
                    "certified" if f == 0 else "linear gain",
                    PDCController(K[None], None, flim, rules=np.ones((1, 4)), name="hinf")))
    out.append(("backstepping", "backstepping", "", "-", BacksteppingController(cfg.vehicle, force_limit_n=flim)))
    designs = [("paper", design_for("fuzzy-hinf", cfg, preset="paper", cache=cache))]
    if not quick:  # 16 solves, once per cache
        designs.append(("paper, per-rule Q", per_rule_paper_design(cfg, cache)))
    designs.append(("physical", design_for("fuzzy-hinf", cfg, preset="physical", cache=cache)))
    if default.spec.name != "clearance":
        designs.append(("clearance", design_for("fuzzy-hinf", cfg, preset="clearance", cache=cache)))
    designs.append((f"{default.spec.name} (default)", default))
    for name, d in designs:
        blend = d.certificate.get("blend", {})
        if d.certified:
            text = "certified, blend covered" if blend.get("covered") else "certified, blend not covered"
            ctrl = controller_from_design(cfg, d)
        else:  # shown for what it does, never handed out by the registry
            text = "not certified (" + ", ".join(d.certificate["failed"]) + ")"
            ctrl = PDCController(d.gains, d.spec.membership, flim, rules=d.rules, name="fuzzy-hinf (uncertified)")
        out.append((f"T-S fuzzy H∞ {name}", "T-S fuzzy", name, text, ctrl))
    return out


def per_rule_paper_design(cfg: Config, cache: DesignCache, on_solve: Callable[[Any], None] | None = None):
    """The paper's own form of Table 3's design, one Lyapunov matrix per rule (16 solves, once per cache).

    Its certificate fails (a blend of its rules is unstable), so it is taken from the cache as
    uncertified and run by the trade-off only, marked so.

    Parameters
    ----------
    cfg : Config
    cache : DesignCache
    on_solve : callable, optional
        Called with the spec before it is solved (not when it is cached).

    Returns
    -------
    Design

    Examples
    --------
    >>> per_rule_paper_design(Config(), DesignCache.from_environment()).spec.common_lyapunov  # doctest: +SKIP
    False
    """
    spec = replace(preset_spec("paper", cfg.vehicle, cfg.actuator.force_limit_n, actuator=cfg.actuator,
                               arc=cfg.arc), common_lyapunov=False)
    return cache.get_or_solve(cfg.vehicle, spec, on_solve, uncertified_ok=True)


def tradeoff(cfg: Config, cache: DesignCache, *, design_path: str | Path | None = None,
             duration_s: float = 3.0, quick: bool = False,
             on_point: Callable[[str], None] | None = None) -> list[dict[str, Any]]:
    """Every family's points on the mild and malevolent bumps, with the ARC inner loop.

    Parameters
    ----------
    cfg : Config
    cache : DesignCache
        Where the LMI designs are found or solved once (the paper per-rule-Q design: ~1 min once).
    design_path : str or Path, optional
        The default fuzzy design from a file instead of the cache.
    duration_s : float
        Simulated seconds of each run.
    quick : bool
        The two ends of the LQR and single-gain families only, and not the paper's per-rule-Q
        design (its 16 solves), for tests.
    on_point : callable, optional
        Called with each system's name before it runs.

    Returns
    -------
    list of dict
        One per system: ``system``, ``family``, ``parameter``, ``certificate``,
        ``rms_body_accel_FR_on_mild`` (m/s^2), ``peak_deflection_ratio_max_on_malevolent``,
        ``bumpstop_contacts_total_on_malevolent``, ``comfort`` and ``clearance`` (the goal's two halves) and
        ``meets_both``.

    Examples
    --------
    >>> points = tradeoff(Config(), DesignCache.from_environment())  # doctest: +SKIP
    >>> [p["system"] for p in points if p["meets_both"]]  # doctest: +SKIP
    """
    inner = make_inner("arc", cfg)
    rows = []
    for system, family, parameter, cert, ctrl in _systems(cfg, cache, design_path, quick):
        if on_point is not None:
            on_point(system)
        m = {}
        for road in ("mild", "malevolent"):
            res = simulate(cfg.vehicle, preset(road), ctrl, inner, duration_s=duration_s, labels=[system])
            res.check()
            m[road] = metrics(res)
        acc = float(m["mild"]["rms_body_accel_FR"])
        peak = float(max(m["malevolent"][f"peak_deflection_ratio_{c}"] for c in CORNERS))
        contacts = int(m["malevolent"]["bumpstop_contacts_total"])
        comfort = acc <= COMFORT_MAX_MPS2
        clearance = contacts == 0 and peak <= CLEARANCE_MAX
        rows.append({"system": system, "family": family, "parameter": parameter, "certificate": cert,
                     "rms_body_accel_FR_on_mild": acc, "peak_deflection_ratio_max_on_malevolent": peak,
                     "bumpstop_contacts_total_on_malevolent": contacts, "comfort": comfort, "clearance": clearance,
                     "meets_both": comfort and clearance})
    return rows


# each family in its controller's colour, the same as in every figure of the tool
_FAMILY_STYLE = {"passive": ("passive", "s"), "lqr": ("lqr", "o"), "hinf + strut": ("hinf", "D"),
                 "backstepping": ("backstepping", "^"), "T-S fuzzy": ("fuzzy-hinf", "*")}
_GOAL = "0.35"  # the goal's lines and shading: a grey no controller has


def _dodge_labels(fig: Any, labels: list[Any], step_pt: float = 9.0, tries: int = 8) -> None:
    """Move each of ``labels`` (annotations in offset points) down, then up, a step at a time until it
    overlaps no label placed before it (at most ``tries`` steps each way)."""
    renderer = fig.canvas.get_renderer()
    placed: list[Any] = []
    for ann in labels:
        x0, y0 = ann.xyann
        for k in [0] + [s * i for i in range(1, tries + 1) for s in (-1, 1)]:
            ann.xyann = (x0, y0 + k * step_pt)
            box = ann.get_window_extent(renderer)
            if not any(box.overlaps(b) for b in placed):
                break
        placed.append(ann.get_window_extent(renderer))


def plot_tradeoff(points: list[dict[str, Any]], path: str | Path) -> None:
    """The trade-off figure: one marker per system, families joined, contacts marked, the goal shaded.

    Parameters
    ----------
    points : list of dict
        What :func:`tradeoff` returned.
    path : str or Path
        The image file.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = [{"system": "passive", "family": "passive", "parameter": "", "certificate": "-",
    ...       "rms_body_accel_FR_on_mild": 0.49, "peak_deflection_ratio_max_on_malevolent": 1.3,
    ...       "bumpstop_contacts_total_on_malevolent": 4,
    ...       "meets_both": False}]
    >>> plot_tradeoff(p, pathlib.Path(tempfile.mkdtemp()) / "t.png")
    """
    from suspension.analysis.plots import colour_of, pyplot

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(11, 6.5))
    ax.axhline(CLEARANCE_MAX, color=_GOAL, lw=1, ls="--")
    ax.axvline(COMFORT_MAX_MPS2, color=_GOAL, lw=1, ls="--")
    ax.axhline(1.0, color="k", lw=1, ls=":")
    ax.fill_between([0, COMFORT_MAX_MPS2], [0, 0], [CLEARANCE_MAX, CLEARANCE_MAX], color=_GOAL, alpha=0.12,
                    zorder=0)
    side = ax.get_yaxis_transform()  # x in axes fraction, y in data
    ax.text(0.01, 1.0, "rattle limit", color="k", va="bottom", fontsize=8, transform=side)
    ax.text(0.01, CLEARANCE_MAX, f"goal: ≤ {CLEARANCE_MAX:g} of the limit, no contact, and"
            f" ≤ {COMFORT_MAX_MPS2:g} m/s² (shaded)", color=_GOAL, va="top", fontsize=8, transform=side)
    labels = []  # every point's label, moved apart once the axes are laid out
    for fam, (controller, marker) in _FAMILY_STYLE.items():
        colour = colour_of(controller)
        pts = [p for p in points if p["family"] == fam]
        if not pts:
            continue
        x = [p["rms_body_accel_FR_on_mild"] for p in pts]
        y = [p["peak_deflection_ratio_max_on_malevolent"] for p in pts]
        if fam in ("lqr", "hinf + strut"):
            ax.plot(x, y, color=colour, lw=1, alpha=0.6)
        for p, xi, yi in zip(pts, x, y, strict=True):
            filled = p["certificate"].startswith("certified") or p["certificate"] in ("-", "linear gain")
            ax.scatter([xi], [yi], s=110 if marker == "*" else 45, marker=marker,
                       facecolors=colour if filled else "none", edgecolors=colour, zorder=3,
                       label=None)
            text = p["parameter"] if fam in ("lqr", "hinf + strut") else (p["parameter"] or p["system"])
            if p["bumpstop_contacts_total_on_malevolent"]:
                text += f" ({p['bumpstop_contacts_total_on_malevolent']} contacts)"
            if not filled:
                text += ", not certified"
            labels.append(ax.annotate(text, (xi, yi), textcoords="offset points", xytext=(6, 4), fontsize=7,
                                      color=colour))
        names = {"hinf + strut": "single-rule H∞ + f × clearance strut (label: f)",
                 "lqr": "LQR (label: deflection reference)"}
        ax.scatter([], [], marker=marker, color=colour, label=names.get(fam, fam))
    ax.scatter([], [], marker="o", facecolors="none", edgecolors="k",
               label="open marker: an LMI design that fails its certificate")
    ax.set_xscale("log")
    xs = [p["rms_body_accel_FR_on_mild"] for p in points]
    ys = [p["peak_deflection_ratio_max_on_malevolent"] for p in points]
    ax.set_xlim(min(xs + [COMFORT_MAX_MPS2]) / 1.5, max(xs + [COMFORT_MAX_MPS2]) * 1.8)
    ax.set_ylim(min(ys + [CLEARANCE_MAX]) - 0.08, max(ys + [1.0]) + 0.08)
    ax.set_xlabel("mild bump: RMS FR body acceleration (m/s²), ARC inner loop")
    ax.set_ylabel("malevolent bump: peak |deflection| / rattle limit (max over corners)")
    ax.set_title(textwrap.fill("Comfort against clearance, every controller family with the ARC hydraulic loop"
                               " (inner arc); the mild (0.03 m) and malevolent (0.12 m) bumps at 10 m/s", 90),
                 fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    fig.tight_layout()
    _dodge_labels(fig, labels)
    fig.savefig(path, dpi=110)
    plt.close(fig)
