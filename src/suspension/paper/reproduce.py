"""``suspension reproduce``: the paper's Section 5 in one run.

Passive, backstepping + ARC and T-S fuzzy H-infinity + ARC on the mild and malevolent bumps;
inner-loop tracking under 1.4 theta (Fig. 6) and the inner loop's frequency response (Fig. 7);
metrics, the paper's claims judged by stated criteria, and a report. Every number in the report
is computed here; nothing is typed in.

Each claim is judged with the paper's own system: Table 3's design as printed (the ``paper``
preset, without the config's ``[design]`` overrides). The tool's default design
(:data:`~suspension.design.presets.DEFAULT_PRESET`, or ``design_path``) runs beside it in the T-S
system's place and is judged by the same criteria in a separate "beyond the paper" section
(``claims.json``'s ``beyond_the_paper``, the ``section`` column of ``metrics.csv``), never counted
in the claims' tally.
"""

from __future__ import annotations

import base64
import dataclasses
import logging
import shlex
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from suspension.analysis.innerloop import frequency_response, tracking_study
from suspension.analysis.plots import PANELS, colour_of, plot_bode, plot_forces, plot_panels, plot_tracking
from suspension.design import Design, DesignCache
from suspension.design.presets import DEFAULT_PRESET
from suspension.model.params import CORNERS, Config, DesignOverrides
from suspension.model.road import preset
from suspension.outputs import atomic_dir, claim_output, provenance, to_json, write_table
from suspension.paper.tradeoff import (
    CLEARANCE_MAX,
    COMFORT_MAX_MPS2,
    per_rule_paper_design,
    plot_tradeoff,
    tradeoff,
)
from suspension.registry import controller_from_design, design_for, make_inner
from suspension.scenario import ControllerChoice, build_controller
from suspension.simulation.engine import FIRST_COMPILE_TEXT, kernels_cached, simulate
from suspension.simulation.metrics import metrics
from suspension.simulation.names import unit
from suspension.simulation.results import Results

__all__ = ["reproduce", "Reproduction", "METRIC_COLUMNS", "table3_design"]

TS = "T-S fuzzy H∞"  # the paper's T-S system: Table 3's design (the paper preset) + ARC
DEFAULT_TS = "T-S fuzzy H∞ (default design)"  # the tool's default design (or --design) + ARC: beyond the paper
SYSTEMS = ("passive", "backstepping", TS, f"{TS}, ideal actuator", DEFAULT_TS, f"{DEFAULT_TS}, ideal actuator",
           "T-S fuzzy H∞ physical, ideal actuator", "T-S fuzzy H∞ physical + ARC")
PAPER_SYSTEMS = SYSTEMS[:3]  # the paper's comparison, which the claims judge; the others are beyond the paper
PAPER_SECTION, BEYOND_SECTION = "paper", "beyond the paper"  # metrics.csv's `section` column
# each design through the ideal actuator the LMIs assume and through the hydraulic ARC loop
# (label: "paper", "default" or "physical"; the report names the default's preset)
CASCADE_PAIRS = (("paper", SYSTEMS[3], SYSTEMS[2]), ("default", SYSTEMS[5], SYSTEMS[4]),
                 ("physical", SYSTEMS[6], SYSTEMS[7]))
# the controller each figure-drawn system runs, for its colour (the same in every figure of the tool)
SYSTEM_CONTROLLERS = {SYSTEMS[0]: "passive", SYSTEMS[1]: "backstepping", TS: "fuzzy-hinf"}
ROADS = ("mild", "malevolent")
PAPER_GAMMA2 = 333.0  # Table 3
SIMILAR = 1.25  # "almost the same" / "as large as": within this factor
CONSIDERABLY = 0.75  # "considerably smaller": at most this fraction

#: The metrics of metrics.csv, under metrics.json's names (units: :mod:`suspension.simulation.names`); each
#: with ``<metric>_change_from_passive_pct`` beside it.
METRIC_COLUMNS = (
    "rms_body_accel_FR", "peak_body_accel_FR", "wk_rms_body_accel_FR", "rms_deflection_FR", "peak_deflection_FR",
    "rms_tyre_deflection_FR", "peak_tyre_deflection_FR", "rms_heave_accel", "peak_heave_accel", "rms_pitch_accel",
    "peak_pitch_accel", "rms_roll_accel", "peak_roll_accel", "peak_deflection_ratio_max", "bumpstop_contacts_total",
    "dynamic_tyre_load_ratio_FR", "rms_force_FR", "peak_force_FR", "actuator_energy_j_total",
)


@dataclass
class Reproduction:
    """Everything the run computed (also returned to the caller and tests).

    Attributes
    ----------
    design : Design
        Table 3's design as printed (the ``paper`` preset): the paper's T-S system, which every
        claim is judged with.
    runs : dict
        ``runs[road][system]``: the recorded :class:`~suspension.simulation.results.Results`.
    table : list of dict
        One row of metrics per system and road, as written to ``metrics.csv`` (``section``:
        ``paper`` for the paper's three systems, ``beyond the paper`` for the others).
    claims : list of dict
        The paper's claims (``id``, ``holds``, the figures they rest on, ``design``: ``paper``), as
        in ``claims.json``; the tally counts these. C6 carries the unfiltered-force view as its
        ``detail`` (one result, counted once).
    tracking, frequency : dict
        The inner-loop tracking study (Fig. 6, the paper design's outer loop) and frequency
        response (Fig. 7).
    figures : dict
        Each figure's file name and the panels it holds.
    tradeoff : list of dict
        The comfort/clearance trade-off's points (:func:`~suspension.paper.tradeoff.tradeoff`).
    default_design : Design or None
        The design shown beyond the paper: the default preset's
        (:data:`~suspension.design.presets.DEFAULT_PRESET`), or the ``design_path`` file.
    beyond : list of dict
        The same criteria with ``default_design`` in the T-S system's place (``counted``: False).
    tracking_default : dict
        The tracking study with ``default_design``'s outer loop (``beyond``'s C6).
    default_source : str
        The ``design_path`` file ``default_design`` came from ("" for the default preset's).
    """

    design: Design
    runs: dict[str, dict[str, Results]]
    table: list[dict[str, Any]]
    claims: list[dict[str, Any]]
    tracking: dict[str, Any]
    frequency: dict[str, Any]
    figures: dict[str, list[str]] = field(default_factory=dict)
    tradeoff: list[dict[str, Any]] = field(default_factory=list)
    default_design: Design | None = None
    beyond: list[dict[str, Any]] = field(default_factory=list)
    tracking_default: dict[str, Any] = field(default_factory=dict)
    default_source: str = ""  # the --design file the default design came from, if any

    @property
    def paper_design(self) -> Design:
        """Table 3's design (the same as :attr:`design`, which the claims are judged with)."""
        return self.design


def _metrics(res: Results) -> dict[str, Any]:
    m = metrics(res)
    m["peak_deflection_ratio_max"] = max(m[f"peak_deflection_ratio_{c}"] for c in CORNERS)
    return m


def _table(runs: dict[str, dict[str, Results]], designs: dict[str, str] | None = None) -> list[dict[str, Any]]:
    """One row per system and road; ``designs``: the design (preset name) of each T-S system."""
    designs = designs or {}
    rows = []
    for road in ROADS:
        ms = {s: _metrics(runs[road][s]) for s in SYSTEMS}
        for s in SYSTEMS:
            row: dict[str, Any] = {"system": s, "road": road,
                                   "section": PAPER_SECTION if s in PAPER_SYSTEMS else BEYOND_SECTION,
                                   "design": designs.get(s, "")}
            for key in METRIC_COLUMNS:
                v = ms[s][key]
                row[key] = v
                base = ms["passive"][key]
                row[f"{key}_change_from_passive_pct"] = (100.0 * (v - base) / base) if (s != "passive" and base) \
                    else None
            rows.append(row)
    return rows


def _row(table, system: str, road: str) -> dict[str, Any]:
    return next(r for r in table if r["system"] == system and r["road"] == road)


def _claims(table, tracking, frequency, design, ts: str = TS) -> list[dict[str, Any]]:
    """The paper's claims judged on ``table`` with ``ts`` as the T-S system, whose design is
    ``design`` (and whose outer loop ran ``tracking``): the paper's (``TS``, Table 3's design) for
    the verdicts, :data:`DEFAULT_TS` for the beyond-the-paper view."""
    bs, ps = PAPER_SYSTEMS[1], PAPER_SYSTEMS[0]
    g = lambda s, r, k: _row(table, s, r)[k]  # noqa: E731
    out = []

    def claim(cid, text, criterion, numbers, holds):
        out.append({"id": cid, "claim": text, "criterion": criterion, "numbers": numbers, "holds": bool(holds),
                    "design": design.spec.name})

    a_ts, a_bs, a_p = (g(s, "mild", "rms_body_accel_FR") for s in (ts, bs, ps))
    ratio = max(a_ts, a_bs) / min(a_ts, a_bs)
    claim("C1", "Mild road: T-S fuzzy performs almost the same as backstepping in acceleration, both"
          " better than passive (Fig. 3a)",
          f"RMS FR acceleration of both actives below passive, and within a factor {SIMILAR} of each other",
          f"RMS FR accel: T-S {a_ts:.3f}, backstepping {a_bs:.3f}, passive {a_p:.3f} m/s² (ratio {ratio:.3f})",
          a_ts < a_p and a_bs < a_p and ratio <= SIMILAR)
    claim("C1b", "Mild road: both actives better than passive (the second half of C1 alone)",
          "RMS FR acceleration of both actives below passive",
          f"T-S {a_ts:.3f}, backstepping {a_bs:.3f}, passive {a_p:.3f} m/s²", a_ts < a_p and a_bs < a_p)
    c_ts, c_bs, c_p = (g(s, "malevolent", "bumpstop_contacts_total") for s in (ts, bs, ps))
    r_ts, r_bs, r_p = (g(s, "malevolent", "peak_deflection_ratio_max") for s in (ts, bs, ps))
    claim("C2", "Malevolent road: both actives keep the suspension off the limit, passive hits it (Fig. 4b)",
          "no bump-stop contact for either active, at least one for passive",
          f"contacts: T-S {c_ts}, backstepping {c_bs}, passive {c_p}; peak |deflection|/limit: T-S"
          f" {r_ts:.2f}, backstepping {r_bs:.2f}, passive {r_p:.2f}",
          c_ts == 0 and c_bs == 0 and c_p > 0)
    t_ts = [g(ts, r, "dynamic_tyre_load_ratio_FR") for r in ROADS]
    t_bs = [g(bs, r, "dynamic_tyre_load_ratio_FR") for r in ROADS]
    claim("C3", "Road holding of T-S fuzzy is not as good as backstepping's (Fig. 3c, 4c)",
          "dynamic tyre load ratio (RMS dynamic load / static load, FR) of T-S above backstepping's on both roads",
          f"mild: T-S {t_ts[0]:.3f}, backstepping {t_bs[0]:.3f}; malevolent: T-S {t_ts[1]:.3f},"
          f" backstepping {t_bs[1]:.3f}", all(a > b for a, b in zip(t_ts, t_bs, strict=True)))
    f_ts, f_bs = g(ts, "mild", "rms_force_FR"), g(bs, "mild", "rms_force_FR")
    fr = max(f_ts, f_bs) / min(f_ts, f_bs)
    claim("C4", "Mild road: backstepping's force is as large as T-S fuzzy's (Fig. 5a)",
          f"RMS FR force within a factor {SIMILAR} of each other",
          f"RMS FR force: T-S {f_ts:.0f} N, backstepping {f_bs:.0f} N (ratio {fr:.3f})", fr <= SIMILAR)
    fm_ts, fm_bs = g(ts, "malevolent", "rms_force_FR"), g(bs, "malevolent", "rms_force_FR")
    pk_ts, pk_bs = g(ts, "malevolent", "peak_force_FR"), g(bs, "malevolent", "peak_force_FR")
    e_ts, e_bs = g(ts, "malevolent", "actuator_energy_j_total"), g(bs, "malevolent", "actuator_energy_j_total")
    claim("C5", "Malevolent road: T-S fuzzy keeps a considerably smaller force than backstepping while"
          " keeping the suspension off the limit (Fig. 5b)",
          f"RMS FR force of T-S at most {CONSIDERABLY:.0%} of backstepping's, and no bump-stop contact for T-S",
          f"RMS FR force: T-S {fm_ts:.0f} N, backstepping {fm_bs:.0f} N ({fm_ts / fm_bs:.0%}); peak: T-S"
          f" {pk_ts:.0f}, backstepping {pk_bs:.0f} N; actuator energy: T-S {e_ts:.0f} J, backstepping"
          f" {e_bs:.0f} J ({e_ts / e_bs:.0%}); T-S contacts {c_ts}",
          fm_ts <= CONSIDERABLY * fm_bs and c_ts == 0)
    claim("C5b", "Malevolent road: T-S fuzzy uses considerably less actuator energy than backstepping",
          f"actuator energy (∫|F·v_rel| over all corners) of T-S at most {CONSIDERABLY:.0%} of backstepping's",
          f"T-S {e_ts:.0f} J, backstepping {e_bs:.0f} J ({e_ts / e_bs:.0%})", e_ts <= CONSIDERABLY * e_bs)
    ea, eb = tracking["errors"]["arc"], tracking["errors"]["backstepping"]
    cmd_text = ("the desired force itself on the continuous command path"
                if frequency.get("command_path") == "continuous" else "the command filter's output")
    claim("C6", "With θ changed to 1.4θ, ARC tracks the desired force better than backstepping (Fig. 6)",
          "RMS tracking error (over the four corners; Fig. 6 shows FR) of ARC below backstepping's, against"
          " the command the inner loop tracks"
          " (one result with its detail C6b, counted once)",
          f"against the command the inner loop tracks ({cmd_text}): ARC {ea['rms_error_filtered_n']:.1f} N,"
          f" backstepping"
          f" {eb['rms_error_filtered_n']:.1f} N; against the unfiltered desired force: ARC"
          f" {ea['rms_error_n']:.1f} N, backstepping {eb['rms_error_n']:.1f} N",
          ea["rms_error_filtered_n"] < eb["rms_error_filtered_n"])
    # the same study against the unfiltered desired force: a view of C6, not a claim of its own (on
    # the continuous command path the two are the same number)
    out[-1]["detail"] = {
        "id": "C6b", "claim": "ARC also tracks the unfiltered desired force better under 1.4θ",
        "criterion": "RMS of actual minus desired force (the command path's own lag included: none on the"
                     " continuous path, the command filter's on the sampled one) below backstepping's",
        "numbers": f"ARC {ea['rms_error_n']:.1f} N, backstepping {eb['rms_error_n']:.1f} N",
        "holds": bool(ea["rms_error_n"] < eb["rms_error_n"]), "counted": False}
    mags = {k: v[0] for k, v in frequency["curves"].items()}
    phs = {k: v[1] for k, v in frequency["curves"].items()}
    worst = max(float(np.abs(m).max()) for m in mags.values())
    lag = min(float(p.min()) for p in phs.values())
    f = frequency["freq_hz"]
    claim("C7", "Inner-loop tracking holds from 0.1 to 10 Hz for sprung mass 1300 and 1500 kg (Fig. 7)",
          "desired → actual force magnitude within ±1 dB over the band, for both masses",
          f"largest |magnitude| {worst:.3f} dB over {f.min():g}–{f.max():g} Hz; phase lag up to"
          f" {-lag:.1f}° (at {f[int(np.argmin(np.min(np.stack(list(phs.values())), axis=0)))]:g} Hz)", worst <= 1.0)
    g2 = design.gamma ** 2
    claim("T3", "Table 3: γ² = 333 for the 16-rule design",
          "our certified γ² within a factor 1.25 of 333",
          f"γ² = {g2:.1f} (status {design.status}, certified: {design.certificate['certified']})",
          abs(np.log(g2 / PAPER_GAMMA2)) <= np.log(SIMILAR))
    return out


def table3_design(cfg: Config, cache: DesignCache, on_solve: Callable[[Any], None] | None = None) -> Design:
    """The design every claim is judged with: Table 3's as printed (the ``paper`` preset) for
    ``cfg.vehicle``; the config's ``[design]`` overrides, which shape the designs beyond the paper,
    do not reach it.

    Parameters
    ----------
    cfg : Config
    cache : DesignCache
    on_solve : callable, optional
        Called with the spec before the design is solved (not when it is shipped or cached).

    Returns
    -------
    Design

    Examples
    --------
    >>> table3_design(Config(), DesignCache.from_environment()).spec.name  # doctest: +SKIP
    'paper'
    """
    return design_for("fuzzy-hinf", dataclasses.replace(cfg, design=DesignOverrides()), preset="paper", cache=cache,
                      on_solve=on_solve)


def reproduce(cfg: Config, out_dir: str | Path, *, quick: bool = False, design_path: str | Path | None = None,
              cache: DesignCache | None = None, progress: Callable[[str], None] | None = None,
              duration_s: float = 3.0, argv: Sequence[str] | None = None) -> Reproduction:
    """Run the comparison and write figures, metrics and report to ``out_dir`` atomically.

    ``out_dir`` is checked and held before any work (:func:`suspension.outputs.claim_output`); ``argv``
    (the command line, if any) is recorded in the provenance block of ``claims.json``.

    Parameters
    ----------
    cfg : Config
    out_dir : str or Path
        Written atomically: all files or none.
    quick : bool
        A 3-point frequency response, and the trade-off's families at their two ends without the
        paper's per-rule-Q design (for tests).
    design_path : str or Path, optional
        The design shown beyond the paper, beside Table 3's, from a file (checked against
        ``cfg.vehicle``, re-certified, 16 rules) instead of the default preset's. The claims are
        judged with Table 3's design whatever is given here.
    cache : DesignCache, optional
        Where the paper, default (unless ``design_path``) and physical designs are found or solved once.
        The reproduction is an application: without one it uses
        :meth:`DesignCache.from_environment` (``$SUSPENSION_CACHE`` or ~/.cache/suspension).
    progress : callable, optional
        Called with each step's message; default: the module's logger at INFO.
    duration_s : float
        Simulated seconds of each run.
    argv : sequence of str, optional

    Returns
    -------
    Reproduction

    Raises
    ------
    ParameterError
        A bad ``out_dir`` or design file (before any work), or a design that cannot be made.

    Examples
    --------
    >>> from suspension.model.params import Config
    >>> rep = reproduce(Config(), "out/paper", quick=True)  # doctest: +SKIP
    >>> sum(c["holds"] for c in rep.claims)  # doctest: +SKIP
    """
    # the folder is this run's from before any work to the end (a second run into it is refused)
    with claim_output(out_dir, command=None if argv is None else shlex.join(["suspension", *argv])):
        return _reproduce(cfg, out_dir, quick=quick, design_path=design_path, cache=cache, progress=progress,
                          duration_s=duration_s, argv=argv)


def _reproduce(cfg: Config, out_dir: str | Path, *, quick: bool, design_path: str | Path | None,
               cache: DesignCache | None, progress: Callable[[str], None] | None, duration_s: float,
               argv: Sequence[str] | None) -> Reproduction:
    if progress is None:
        progress = logging.getLogger(__name__).info
    if cache is None:
        cache = DesignCache.from_environment()
    t_start = time.perf_counter()

    def step(msg: str):
        progress(f"[{time.perf_counter() - t_start:6.1f} s] {msg}")

    # beyond the paper: a file (checked against cfg.vehicle, re-certified, 16 rules; never solved), else
    # the default preset's
    from_file = None if design_path is None else design_for("fuzzy-hinf", cfg, design_path=design_path)
    default_name = DEFAULT_PRESET if from_file is None else from_file.spec.name
    # every design of the run, numbered: a solve says which of them it is (the others are shipped or cached)
    plan: list[tuple[str, Callable[[Callable[[Any], None]], Any]]] = [
        ("paper, fuzzy-hinf", lambda cb: table3_design(cfg, cache, on_solve=cb))]
    if from_file is None:
        plan.append((f"{DEFAULT_PRESET}, fuzzy-hinf",
                     lambda cb: design_for("fuzzy-hinf", cfg, cache=cache, on_solve=cb)))
    plan += [("physical, fuzzy-hinf", lambda cb: design_for("fuzzy-hinf", cfg, preset="physical", cache=cache,
                                                            on_solve=cb)),
             ("clearance, hinf: the trade-off's single gain",
              lambda cb: design_for("hinf", cfg, preset="clearance", cache=cache, on_solve=cb))]
    if default_name != "clearance":
        plan.append(("clearance, fuzzy-hinf: the trade-off's",
                     lambda cb: design_for("fuzzy-hinf", cfg, preset="clearance", cache=cache, on_solve=cb)))
    if not quick:
        plan.append(("paper with one Q per rule, fuzzy-hinf: the trade-off's, 16 solves",
                     lambda cb: per_rule_paper_design(cfg, cache, on_solve=cb)))
    step(f"T-S fuzzy H-infinity designs: {len(plan)} (shipped for the default car, else solved once and cached)")
    got = []
    for k, (label, get) in enumerate(plan, 1):
        got.append(get(lambda spec, _k=k, _label=label: step(
            f"solving design {_k} of {len(plan)} ({_label}; cached afterwards) ...")))
    paper_design, physical_design = got[0], got[2 if from_file is None else 1]
    default_design = got[1] if from_file is None else from_file
    fuzzy = controller_from_design(cfg, paper_design)
    default_fuzzy = controller_from_design(cfg, default_design)
    physical = controller_from_design(cfg, physical_design)
    controllers = {
        SYSTEMS[0]: (build_controller(ControllerChoice("passive"), cfg), make_inner("ideal", cfg)),
        SYSTEMS[1]: (build_controller(ControllerChoice("backstepping"), cfg), make_inner("arc", cfg)),
        SYSTEMS[2]: (fuzzy, make_inner("arc", cfg)),
        SYSTEMS[3]: (fuzzy, make_inner("ideal", cfg)),
        SYSTEMS[4]: (default_fuzzy, make_inner("arc", cfg)),
        SYSTEMS[5]: (default_fuzzy, make_inner("ideal", cfg)),
        SYSTEMS[6]: (physical, make_inner("ideal", cfg)),
        SYSTEMS[7]: (physical, make_inner("arc", cfg)),
    }
    designs = {SYSTEMS[2]: paper_design.spec.name, SYSTEMS[3]: paper_design.spec.name,
               SYSTEMS[4]: default_design.spec.name, SYSTEMS[5]: default_design.spec.name,
               SYSTEMS[6]: physical_design.spec.name, SYSTEMS[7]: physical_design.spec.name}
    if kernels_cached(["fused", "stepped"]) is False:  # a first run: the compile is its own step, said so
        step(f"compiling the simulation kernels ({FIRST_COMPILE_TEXT}) ...")
        for ctrl, inner in (controllers[SYSTEMS[0]], controllers[SYSTEMS[1]]):  # the fused and the stepped driver
            metrics(simulate(cfg.vehicle, preset("mild"), ctrl, inner, duration_s=0.002, labels=["compile"]))
    runs: dict[str, dict[str, Results]] = {}
    for road in ROADS:
        runs[road] = {}
        for name, (ctrl, inner) in controllers.items():
            step(f"simulating {name} on the {road} road")
            runs[road][name] = simulate(cfg.vehicle, preset(road), ctrl, inner, duration_s=duration_s,
                                        labels=[name])
    step("inner-loop tracking with theta = 1.4 theta_nominal (Fig. 6; Table 3's and the default design's outer loop)")
    tracking = tracking_study(cfg, fuzzy, theta_factor=1.4, road="malevolent", duration_s=duration_s)
    tracking_default = tracking_study(cfg, default_fuzzy, theta_factor=1.4, road="malevolent", duration_s=duration_s)
    step("inner-loop frequency response, 0.1-10 Hz, 1300 and 1500 kg, valve lag off and on (Fig. 7)")
    last = [time.perf_counter()]

    def blocks(done: int, total: int) -> None:  # progress inside the one long step
        if time.perf_counter() - last[0] > 2.0:
            last[0] = time.perf_counter()
            step(f"  frequency response: {100 * done // total}% of the sine sweep")
    frequency = _frequency(cfg, quick, blocks)
    step("the comfort/clearance trade-off: every family on both bumps with ARC"
         + ("" if quick else " (the paper per-rule-Q design: shipped for the default car, else 16 solves once)"))
    trade = tradeoff(cfg, cache, design_path=design_path, duration_s=duration_s, quick=quick,
                     on_point=lambda name: step(f"  trade-off: {name}"))
    table = _table(runs, designs)
    claims = _claims(table, tracking, frequency, paper_design)  # the verdicts: Table 3's design only
    beyond = [{**c, "counted": False} for c in _claims(table, tracking_default, frequency, default_design,
                                                      ts=DEFAULT_TS)]
    rep = Reproduction(paper_design, runs, table, claims, tracking, frequency, tradeoff=trade,
                       default_design=default_design, beyond=beyond, tracking_default=tracking_default,
                       default_source="" if design_path is None else str(design_path))
    # the claims' design is the provenance's design; the one beyond the paper is recorded beside it
    prov = provenance(cfg, argv=argv, controller=", ".join(SYSTEMS), inner="ideal, arc (per system; see report.md)",
                      controller_obj=fuzzy, road={r: preset(r).describe() for r in ROADS}, dt_s=1e-3,
                      duration_s=duration_s, engine="numpy", quick=quick,
                      beyond_the_paper={"system": DEFAULT_TS, "design": default_design.spec.name,
                                        "design_sha256": default_fuzzy.design_sha256,
                                        "design_path": None if design_path is None else str(design_path)})
    step("writing figures, metrics and report")
    with atomic_dir(out_dir) as tmp:
        _write_all(rep, cfg, tmp, quick, prov)
    step(f"done: {Path(out_dir) / 'report.html'}")
    progress(f"total time {time.perf_counter() - t_start:.1f} s")
    return rep


def _frequency(cfg: Config, quick: bool, blocks: Any) -> dict[str, Any]:
    """Fig. 7: the inner loop as built (the actuator's command path), with the configured valve
    lag and with the datasheet lag the cascade certificate checks; one set of curves per mass and lag."""
    kw: dict[str, Any] = {"freqs_hz": [0.1, 1.0, 10.0], "periods": 1, "settle_s": 2.0} if quick else {}
    lags = (cfg.actuator.valve_time_constant_s, cfg.actuator.datasheet_valve_time_constant_s)
    return frequency_response(cfg, on_block=blocks, valve_lags_s=lags, **kw)


# ------------------------------------------------------------------------------------ writing
def _legend_labels(rep: Reproduction) -> dict[str, str]:
    """Each figure-drawn system's legend text: its controller, the design it flies and its inner loop."""
    d = rep.design.spec.name
    return {SYSTEMS[0]: "passive", SYSTEMS[1]: "backstepping (inner arc)", TS: f"{TS} (design {d}, inner arc)"}


def _write_all(rep: Reproduction, cfg: Config, tmp: Path, quick: bool, prov: dict[str, Any]) -> None:
    lim = cfg.vehicle.rattle_limit_m
    legend = _legend_labels(rep)
    # the figures' lines are named by legend text (design and inner loop), coloured by controller
    paper = {r: {legend[s]: rep.runs[r][s] for s in PAPER_SYSTEMS} for r in ROADS}
    colours = {legend[s]: colour_of(c) for s, c in SYSTEM_CONTROLLERS.items()}
    road = {r: f"{r} road ({preset(r).height_m:g} m bump) at {preset(r).speed_mps:g} m/s" for r in ROADS}
    plot_panels(paper["mild"], tmp / "fig3.png", f"Fig. 3: {road['mild']}", lim, colours=colours)
    plot_panels(paper["malevolent"], tmp / "fig4.png", f"Fig. 4: {road['malevolent']}", lim, colours=colours)
    plot_forces({road[r]: {legend[s]: paper[r][legend[s]] for s in PAPER_SYSTEMS[1:]} for r in ROADS},
                tmp / "fig5.png", colours=colours,
                title="Fig. 5: actuator forces of the active systems (hydraulic actuators under ARC), both roads")
    tr = rep.tracking["runs"]
    t = tr["arc"].time_s
    sampled = cfg.actuator.command_path != "continuous"  # the inner loop tracks the command filter's output
    fig6 = plot_tracking(t, tr["arc"]["force_desired"][:, 0, 0], {law: tr[law]["force"][:, 0, 0] for law in tr},
                         tmp / "fig6.png",
                         tracked={law: tr[law]["force_filtered"][:, 0, 0] for law in tr} if sampled else None,
                         title=f"Fig. 6: inner-loop force tracking, ARC against backstepping, θ = 1.4 θ_nominal in"
                         f" the plant; outer loop {TS} (design {rep.design.spec.name}); {road['malevolent']};"
                         f" {cfg.actuator.command_path} command path")
    plot_bode(rep.frequency["freq_hz"], rep.frequency["curves"], tmp / "fig7.png",
              f"Fig. 7: inner loop ARC, desired → actual force, {len(rep.frequency['freq_hz'])} frequencies,"
              f" {rep.frequency['command_path']} command path;\ncar on a flat road (no outer loop), sprung mass"
              " 1300 and 1500 kg, without and with the datasheet valve lag")
    rep.figures = {
        "fig3.png": [p[0] for p in PANELS], "fig4.png": [p[0] for p in PANELS],
        "fig5.png": [f"{road[r]}: {c} actuator force" for r in ROADS for c in CORNERS],
        "fig6.png": fig6,
        "fig7.png": ["magnitude", "phase"],
    }
    plot_tradeoff(rep.tradeoff, tmp / "tradeoff.png")
    rep.figures["tradeoff.png"] = ["RMS FR body acceleration on the mild bump against peak deflection / limit on"
                                   " the malevolent bump, every family, ARC"]
    write_table(tmp / "tradeoff.csv", rep.tradeoff, columns=list(rep.tradeoff[0]))
    (tmp / "figures.json").write_text(to_json(rep.figures, "figures.json", indent=1), encoding="utf-8")
    write_table(tmp / "metrics.csv", rep.table, columns=list(rep.table[0]))  # the header: the first row's keys
    md_table = _metrics_markdown(rep.table)
    (tmp / "metrics.md").write_text(md_table, encoding="utf-8")
    (tmp / "claims.json").write_text(to_json({"provenance": prov, "claims": rep.claims,
                                              "beyond_the_paper": rep.beyond}, "claims.json", indent=1,
                                             ensure_ascii=False), encoding="utf-8")
    report = _report_markdown(rep, md_table, quick, cfg)
    (tmp / "report.md").write_text(report, encoding="utf-8")
    (tmp / "assumptions.md").write_text(_assumptions_text(), encoding="utf-8")  # what report.md links
    (tmp / "report.html").write_text(_report_html(report, tmp), encoding="utf-8")


def _fmt(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _metrics_markdown(table) -> str:
    out = []
    for section, title in ((PAPER_SECTION, "The paper's systems (Table 3's design): what the claims are judged on"),
                           (BEYOND_SECTION, "Beyond the paper (not counted in the claims): the default design,"
                                            " the ideal actuator, the physical preset")):
        rows = [r for r in table if r["section"] == section]
        out += [f"**{title}**", "",
                "| metric | unit | " + " | ".join(f"{r['system']} ({r['road']})" for r in rows) + " |",
                "|---|---|" + "---|" * len(rows),
                "| design | | " + " | ".join(r["design"] or "-" for r in rows) + " |"]
        for col in METRIC_COLUMNS:
            cells = []
            for r in rows:
                v, pct = r[col], r[f"{col}_change_from_passive_pct"]
                cells.append(_fmt(v) + (f" ({pct:+.0f} %)" if pct is not None else ""))
            out.append(f"| {col} | {unit(col)} | " + " | ".join(cells) + " |")
        out.append("")
    return "\n".join(out) + "\nIn brackets: change against passive on the same road.\n"


def _design_text(d: Design) -> str:
    """What a 16-rule design is, in a sentence (its preset and rule form)."""
    text = f"preset `{d.spec.name}`" + (f", rule form `{d.spec.rule_form}`" if d.spec.rule_form != "per-rule" else "")
    if d.spec.rule_form == "two-gain":
        return (text + ": a corner far from its stop gets the comfort gain (the single-rule LMIs (26)–(28) with"
                " Table 3's values), a corner near its stop the comfort gain plus a strut spring"
                f" {d.spec.clearance_stiffness_n_per_m:g} N/m and damper {d.spec.clearance_damping_ns_per_m:g} N s/m;"
                f" the membership moves between {d.spec.membership.low_m:g} and {d.spec.membership.high_m:g} m of"
                " deflection; one Lyapunov matrix certifies all 16 rules, and so the blend as it occurs")
    if d.spec.rule_form == "whole-car":
        return (text + f": a comfort gain ({d.spec.comfort_synthesis} synthesis) drives the whole car while every"
                f" corner is far from its stop, a clearance gain ({d.spec.clearance_synthesis}) once one is near it"
                f" (the membership moves between {d.spec.membership.low_m:g} and {d.spec.membership.high_m:g} m of"
                " deflection); one Lyapunov matrix certifies the blend")
    return text + ": LMIs (26)–(28), one common Lyapunov matrix"


def _certificate_lines(d: Design) -> list[str]:
    cert = d.certificate
    lines = [f"γ² = {d.gamma ** 2:.2f}, solver {d.solver} status `{d.status}`, {d.n_rules} rules,"
             f" certified: **{'yes' if cert['certified'] else 'no'}**."
             + (f" Its comfort rule's own γ² = {d.gamma_joint ** 2:.2f} (Table 3: {PAPER_GAMMA2:g})."
                if d.spec.rule_form == "two-gain" and d.gamma_joint is not None else ""), ""]
    blend = cert.get("blend")
    if blend:
        lines += [f"What the certificate proves about the blend (covered: **{'yes' if blend['covered'] else 'no'}**):"
                  f" {blend['proves']}." + (f" It does not prove {blend['does_not_prove']}." if blend["does_not_prove"]
                                           else ""), ""]
    lines += ["| certificate check | figure | passed |", "|---|---|---|"]
    for name, chk in cert["checks"].items():
        ok = "yes" if chk["passed"] else "NO"
        lines.append(f"| {name} | {_fmt(chk.get('figure'))} {chk.get('where', '')} | {ok} |")
    return lines + [""]


def _cell(x: str) -> str:
    return x.replace("|", "\\|")  # a pipe would end the table cell


def _claim_rows(claims: list[dict[str, Any]]) -> list[str]:
    rows = []
    for c in claims:
        rows.append(f"| {c['id']} | {_cell(c['claim'])} | {_cell(c['criterion'])} | {_cell(c['numbers'])} |"
                    f" {'**yes**' if c['holds'] else '**no**'} |")
        d = c.get("detail")
        if d:  # a view of the same result: shown under it, not counted apart
            rows.append(f"| ↳ {d['id']} (detail of {c['id']}, not counted apart) | {_cell(d['claim'])} |"
                        f" {_cell(d['criterion'])} | {_cell(d['numbers'])} | {'yes' if d['holds'] else 'no'} |")
    return rows


def _report_markdown(rep: Reproduction, md_table: str, quick: bool, cfg: Config) -> str:
    d, dd = rep.design, rep.default_design
    held = sum(c["holds"] for c in rep.claims)
    failed = [c["id"] for c in rep.claims if not c["holds"]]
    lines = [
        "# Reproduction of Zhou, Yu, Zhao & Zhu: T-S fuzzy H∞ control of a 7-DoF electrohydraulic suspension",
        "",
        "Generated by `suspension reproduce`" + (" (quick variant: 3-point frequency response)" if quick else "")
        + ". Every number and figure below is computed by this run.",
        "",
        "## Systems and design",
        "- **passive**: Table 2's springs and dampers, no actuator force.",
        "- **backstepping**: full-car backstepping driving heave, pitch and roll to zero (the paper's own"
        " baseline is not given; see the assumptions), with a wheel (groundhook) damper so its wheel hop"
        " decays at least as fast as the passive car's; forces tracked by the ARC inner loop.",
        "- **T-S fuzzy H∞**: 16 rules (Table 1), PDC blending, forces tracked by the ARC inner loop (eq. 46);"
        f" Table 3's design as printed, the paper's own system ({_design_text(d)}"
        + ("; the config's `[design]` overrides apply to the designs beyond the paper only" if cfg.design
           else "") + ").",
        "",
        "Every claim below is judged with these three systems only. The tool's default design runs beside"
        " them in a separate section, *Beyond the paper*, and is not counted.",
        "",
        "The LMI design of the T-S system (Table 3): " + _certificate_lines(d)[0],
        "",
        *_certificate_lines(d)[2:],
        f"## The paper's claims, judged with Table 3's design: {held} of {len(rep.claims)} hold here", "",
        "| | claim | criterion | numbers (Table 3's design) | holds |", "|---|---|---|---|---|",
        *_claim_rows(rep.claims),
        "",
        ("With Table 3's design, " + ", ".join(failed) + " do not hold in this reproduction; their numbers are in"
         " the table." if failed else "Every claim holds with Table 3's design.")
        + " No parameter was tuned to make a claim hold. The choices behind every number are listed in"
        " [assumptions.md](assumptions.md) (see *Assumptions* below).", "",
    ]
    pd = rep.design
    rg = [] if pd.rule_gammas is None else pd.rule_gammas.tolist()
    if rg:
        lines += [f"Per-rule bounds of the `paper` preset's design (each rule's own minimum with the common Q"
                  f" fixed): γ_j² from {min(rg) ** 2:.2f} to {max(rg) ** 2:.2f}, against the joint γ² ="
                  f" {pd.gamma ** 2:.2f}: with one Lyapunov matrix and acceleration rows only, the rules cannot"
                  " do better than the joint gain, so they barely differ (see *Assumptions*).", ""]
    if dd is not None:
        lines += _beyond_markdown(rep, dd)
    lines += _tradeoff_markdown(rep.tradeoff)
    row = lambda s, r: _row(rep.table, s, r)  # noqa: E731
    lines += ["## Beyond the paper: the physical preset", "",
              "The same 16-rule design with δ = the rattle limit, σ from the actuator's force limit and ρ from"
              " the mild road's energy, so that eq. (38)–(41) guarantee the bounds on that road, and a pole"
              " region set from the actuator's bandwidth (see *Assumptions*):", "",
              "| road | system | RMS FR accel (m/s²) | peak deflection / limit | bump-stop contacts"
              " | RMS FR force (N) |",
              "|---|---|---|---|---|---|"]
    for r in ROADS:
        for sname in (SYSTEMS[0], TS, DEFAULT_TS, SYSTEMS[6], SYSTEMS[7]):
            x = row(sname, r)
            lines.append(f"| {r} | {sname} | {x['rms_body_accel_FR']:.3f} | {x['peak_deflection_ratio_max']:.2f} |"
                         f" {x['bumpstop_contacts_total']} | {x['rms_force_FR']:.0f} |")
    lines += ["", "## Beyond the paper: does the cascade deliver the design?", "",
              "The LMIs model the actuator as ideal (saturation aside). Each design preset, through the ideal"
              " actuator and through the hydraulic actuator under ARC (command path:"
              f" {cfg.actuator.command_path}); ratio = ARC / ideal. Criterion: RMS FR body acceleration and"
              " RMS FR force within 10 % on the mild road, the same bump-stop contacts and a peak deflection"
              " ratio within 0.05 on the malevolent road.", "",
              "| preset | road | RMS FR accel ideal / ARC (ratio) | RMS FR force ideal / ARC (ratio)"
              " | contacts ideal / ARC | peak deflection / limit ideal / ARC | within the criterion |",
              "|---|---|---|---|---|---|---|"]
    for preset_name, ideal, arc in CASCADE_PAIRS:
        if preset_name == "default":
            preset_name = f"{_row(rep.table, arc, ROADS[0])['design']} (default)"
        for r in ROADS:
            a, b = row(ideal, r), row(arc, r)
            ra = b["rms_body_accel_FR"] / a["rms_body_accel_FR"] if a["rms_body_accel_FR"] else float("nan")
            rf = b["rms_force_FR"] / a["rms_force_FR"] if a["rms_force_FR"] else float("nan")
            if r == "mild":
                ok = abs(ra - 1) <= 0.10 and abs(rf - 1) <= 0.10
            else:
                ok = (a["bumpstop_contacts_total"] == b["bumpstop_contacts_total"]
                      and abs(a["peak_deflection_ratio_max"] - b["peak_deflection_ratio_max"]) <= 0.05)
            lines.append(f"| {preset_name} | {r} | {a['rms_body_accel_FR']:.4f} / {b['rms_body_accel_FR']:.4f}"
                         f" ({ra:.3f}) |"
                         f" {a['rms_force_FR']:.1f} / {b['rms_force_FR']:.1f} ({rf:.3f}) |"
                         f" {a['bumpstop_contacts_total']} / {b['bumpstop_contacts_total']} |"
                         f" {a['peak_deflection_ratio_max']:.3f} / {b['peak_deflection_ratio_max']:.3f} |"
                         f" {'**yes**' if ok else '**no**'} |")
    cas = d.certificate.get("cascade")
    if cas:
        bw = cas.get("inner_bandwidth_hz")
        lines += ["", f"Cascade certificate of Table 3's ({d.spec.name}) design (plant + every rule's and blend's gain"
                  f" + the linearized inner loop): outer loop's fastest pole {cas['outer_fastest_pole_hz']:.1f} Hz;"
                  " inner loop's bandwidth " + ("unbounded" if bw is None else f"{bw:.1f} Hz") + " without a"
                  f" valve lag, {cas['inner_bandwidth_valve_lag_hz']:.1f} Hz with the datasheet lag"
                  f" ({cas['valve_lag_s'] * 1e3:.2g} ms); worst cascade real part {cas['max_real_per_s']:.3g}/s"
                  f" and {cas['max_real_valve_lag_per_s']:.3g}/s (limit {cas['limit_per_s']:.3g}/s)."]
    lines += [""]
    for fig, title in (("fig3.png", "Fig. 3: mild road"), ("fig4.png", "Fig. 4: malevolent road"),
                       ("fig5.png", "Fig. 5: actuator forces"), ("fig6.png", "Fig. 6: inner-loop tracking, 1.4θ"),
                       ("fig7.png", "Fig. 7: inner-loop frequency response")):
        lines += [f"## {title}", "", f"![{title}]({fig})", ""]
    lines += ["## Metrics", "", md_table, ""]
    # linked, not appended: the package's copy of docs/assumptions.md is written beside the report
    heads = [h[3:].strip() for h in _assumptions_text().splitlines() if h.startswith("## ")]
    lines += ["## Assumptions", "",
              "Where the paper was silent or wrong, and what this tool does there, item by item:"
              " [assumptions.md](assumptions.md) in this folder (the package's copy of docs/assumptions.md)."
              " Its sections: " + "; ".join(heads) + ".", ""]
    return "\n".join(lines) + "\n"


def _assumptions_text() -> str:
    """The assumptions the package ships (the same text as docs/assumptions.md)."""
    return resources.files("suspension").joinpath("data/assumptions.md").read_text(encoding="utf-8")


def _beyond_markdown(rep: Reproduction, dd: Design) -> list[str]:
    """The default design (or the --design file) in the T-S system's place, by the claims' criteria."""
    src = (f"the design file `{rep.default_source}`" if rep.default_source
           else "the tool's default")
    which = "the design file" if rep.default_source else "the default design"
    lines = [f"## Beyond the paper: {which} ({dd.spec.name}) in the T-S system's place", "",
             f"**Not counted in the claims above.** The paper did not have this design: {src}"
             f" ({_design_text(dd)}), through the same ARC inner loop, judged by the same criteria on the"
             f" same runs of passive and backstepping. System `{DEFAULT_TS}` in metrics.csv (section"
             f" `{BEYOND_SECTION}`).", "",
             "Its LMI design: " + _certificate_lines(dd)[0], "",
             "| | claim | criterion | numbers (default design) | would hold | with Table 3's design |",
             "|---|---|---|---|---|---|"]
    paper = {c["id"]: c["holds"] for c in rep.claims}
    for row in _claim_rows(rep.beyond):
        cid = row.split(" | ")[0].lstrip("| ").split(" ")[0]
        same = paper.get(cid)
        lines.append(row + (f" {'yes' if same else 'no'} |" if same is not None and not row.startswith("| ↳")
                            else " |"))
    held = sum(c["holds"] for c in rep.beyond)
    lines += ["", f"With the default design {held} of {len(rep.beyond)} of the criteria would be met (against"
              f" {sum(c['holds'] for c in rep.claims)} with Table 3's design); C7 (the inner loop alone) is the same"
              " run in both.", "",
              "| road | system | design | RMS FR accel (m/s²) | Wk RMS FR accel (m/s²) | peak deflection / limit"
              " | bump-stop contacts | dynamic tyre load / static, FR | RMS FR force (N) |",
              "|---|---|---|---|---|---|---|---|---|"]
    for r in ROADS:
        for sname in (SYSTEMS[0], SYSTEMS[1], TS, DEFAULT_TS):
            x = _row(rep.table, sname, r)
            lines.append(f"| {r} | {sname} | {x['design'] or '-'} | {x['rms_body_accel_FR']:.3f} |"
                         f" {x['wk_rms_body_accel_FR']:.3f} | {x['peak_deflection_ratio_max']:.2f} |"
                         f" {x['bumpstop_contacts_total']} |"
                         f" {x['dynamic_tyre_load_ratio_FR']:.3f} | {x['rms_force_FR']:.0f} |")
    return lines + [""]


def _tradeoff_markdown(points: list[dict[str, Any]]) -> list[str]:
    if not points:
        return []
    both = [p for p in points if p["meets_both"]]
    single = [p for p in both if p["family"] in ("lqr", "hinf + strut")]
    lines = ["## Beyond the paper: comfort on the mild bump and clearance on the malevolent one", "",
             f"The goal: RMS FR body acceleration ≤ {COMFORT_MAX_MPS2:g} m/s² on the mild bump, and on the"
             f" malevolent bump no bump-stop contact and peak |deflection| ≤ {CLEARANCE_MAX:g} of the rattle limit,"
             " all with the ARC hydraulic loop. Every family (see tradeoff.csv):", "",
             "![trade-off](tradeoff.png)", "",
             "| system | certificate | RMS FR accel, mild (m/s²) | peak deflection / limit, malevolent | contacts"
             " | comfort | clearance |", "|---|---|---|---|---|---|---|"]
    for p in points:
        lines.append(f"| {p['system']} | {p['certificate']} | {p['rms_body_accel_FR_on_mild']:.3f} |"
                     f" {p['peak_deflection_ratio_max_on_malevolent']:.3f} |"
                     f" {p['bumpstop_contacts_total_on_malevolent']} |"
                     f" {'yes' if p['comfort'] else 'no'} | {'yes' if p['clearance'] else 'no'} |")
    lines.append("")
    if single:
        lines.append("**A single linear gain meets both**: " + ", ".join(p["system"] for p in single)
                     + "; so the fuzzy blend is not what buys the result.")
    else:
        lines.append("**No single linear gain of the LQR or single-rule H∞ families meets both**; "
                     + ("the systems that do: " + ", ".join(f"{p['system']} ({p['certificate']})" for p in both)
                        if both else "and neither does any other system") + ".")
    return lines + [""]


def _report_html(md: str, folder: Path) -> str:
    import markdown

    body = markdown.markdown(md, extensions=["tables"])
    for name in sorted(p.name for p in folder.glob("*.png")):  # every figure the report shows
        data = base64.b64encode((folder / name).read_bytes()).decode()
        body = body.replace(f'src="{name}"', f'src="data:image/png;base64,{data}"')
    style = ("body{font-family:sans-serif;max-width:1150px;margin:2em auto;line-height:1.4}"
             "table{border-collapse:collapse;font-size:90%}td,th{border:1px solid #bbb;padding:3px 6px}"
             "img{max-width:100%}")
    return (f"<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>suspension reproduction</title>"
            f"<style>{style}</style></head><body>\n{body}\n</body></html>\n")
