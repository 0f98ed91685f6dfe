"""The ``suspension`` command line.

Every bad input ends in one line ``suspension: error: ...`` on stderr and exit code 2, with no
output files written: each command checks its ``--out`` (:mod:`suspension.outputs`) and its other
inputs before any work, and writes through :func:`suspension.outputs.atomic_dir`.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

from suspension.exceptions import MissingDependencyError, ParameterError, SimulationError
from suspension.model.params import CORNERS, Config, load_config

__all__ = ["main"]

from suspension.design.spec import DEFAULT_PRESET, PRESETS  # noqa: E402
from suspension.registry import CONTROLLERS, INNER  # noqa: E402  (names only; no heavy imports)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # argparse's own errors: one line, exit 2
        self.exit(2, f"suspension: error: {message}\n")


def _config(path: str | None) -> Config:
    """``--config``, every table checked before any work, ``[design]`` against every preset's spec."""
    if not path:
        return Config()
    cfg = load_config(path)
    if cfg.design:
        from suspension.design.overrides import check_overrides

        try:
            check_overrides(cfg)
        except ParameterError as exc:
            raise ParameterError(f"config file {str(path)!r}: {exc}") from None
    return cfg


def _note_solve(spec) -> None:
    sys.stderr.write(f"computing the {spec.name} LMI design once (it is cached afterwards)...\n")


def _controller(args: argparse.Namespace, cfg):
    """The outer controller of ``--controller``, ``--design``, ``--preset``: the CLI's "load the
    file or get the preset from the cache". The option checks name the CLI's flags; the design
    itself comes from the registry, the cache from ``$SUSPENSION_CACHE`` (or ~/.cache/suspension).
    """
    from suspension.design import DesignCache, load_design
    from suspension.registry import DESIGN_RULES, design_for, make_controller

    name = args.controller
    if name not in DESIGN_RULES:
        for option, value in (("--design", args.design), ("--preset", args.preset)):
            if value is not None:
                raise ParameterError(f"{option} = {str(value)!r}: --controller {name} takes no LMI design;"
                                     f" only {' and '.join(DESIGN_RULES)} do")
        return make_controller(name, cfg)
    if args.design is not None and args.preset is not None:
        raise ParameterError(f"--preset = {args.preset!r} with --design = {str(args.design)!r}: a design file"
                             " carries its own preset; give one or the other")
    if args.design is not None:
        design = load_design(args.design, cfg.vehicle)
        want = DESIGN_RULES[name]
        if design.n_rules != want:  # said with the flags; the registry would say it with its names
            other = {v: k for k, v in DESIGN_RULES.items()}.get(design.n_rules)
            hint = f"; it is a design for --controller {other}" if other else ""
            raise ParameterError(f"--design = {str(args.design)!r}: holds a {design.n_rules}-rule design;"
                                 f" --controller {name} needs {want} rule{'s' if want > 1 else ''}{hint}")
    else:
        design = design_for(name, cfg, preset=args.preset, cache=DesignCache.from_environment(),
                            on_solve=_note_solve)
    return make_controller(name, cfg, design=design)


LOG_PROGRESS_EVERY_S = 10.0  # a progress line at most this often when stderr is a log


def _progress(label: str):
    """A progress callback for steps longer than a second (stderr, so --json stays clean).

    On a terminal one line is rewritten in place; to a log or a pipe a whole line is written at
    most every ``LOG_PROGRESS_EVERY_S`` and at the end, never a carriage return.
    """
    start = time.perf_counter()
    last = [start]
    tty = sys.stderr.isatty()

    def cb(done: int, total: int) -> None:
        now = time.perf_counter()
        text = f"{label}: {100 * done // total:3d}% ({now - start:.1f} s)"
        if tty:
            if now - start > 1.0 or done == total:
                sys.stderr.write(f"\r{text}" + ("\n" if done == total else ""))
        elif (done == total and now - start > 1.0) or now - last[0] >= LOG_PROGRESS_EVERY_S:
            last[0] = now
            sys.stderr.write(text + "\n")
        sys.stderr.flush()
    return cb


def cmd_modes(args: argparse.Namespace) -> int:
    from suspension.model.plant import modes

    rows = modes(_config(args.config).vehicle)
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        print(f"{'mode':>4} {'frequency (Hz)':>15} {'damping ratio':>14}  {'dominant motion (energy share)'}")
        for i, r in enumerate(rows, 1):
            print(f"{i:>4} {r['frequency_hz']:>15.3f} {r['damping_ratio']:>14.3f}  {r['label']} ({r['share']:.2f})")
    return 0


def cmd_simulate(args: argparse.Namespace) -> int:
    from suspension.analysis.plots import plot_panels
    from suspension.model.road import parse_road
    from suspension.outputs import atomic_dir, check_out_dir, provenance, to_json
    from suspension.registry import make_inner
    from suspension.simulation.engine import simulate
    from suspension.simulation.metrics import check_sample_rate, metrics

    # Everything that can be refused is refused before the (possibly long) run.
    check_out_dir(args.out)
    check_sample_rate(args.dt, "--dt")
    cfg = _config(args.config)
    # The road is sized to and checked for this run before the (possibly slow) controller design.
    if args.seed is not None and not str(args.road).strip().startswith("iso8608"):
        raise ParameterError(f"--seed = {args.seed}: applies to a random road (iso8608:...) only, not"
                             f" --road {args.road}")
    road = parse_road(args.road, speed_mps=args.speed, seed=0 if args.seed is None else args.seed,
                      duration_s=args.duration)
    road.check_run(args.duration, args.dt, cfg.vehicle.a_m + cfg.vehicle.b_m)
    controller = _controller(args, cfg)
    inner = make_inner(args.inner, cfg)
    res = simulate(cfg.vehicle, road, controller, inner, duration_s=args.duration, dt_s=args.dt,
                   labels=[args.controller], on_block=_progress("simulate"))
    m = metrics(res)
    prov = provenance(cfg, argv=args.argv, controller=args.controller, inner=args.inner, controller_obj=controller,
                      design_path=args.design, road=road, dt_s=args.dt, duration_s=args.duration,
                      engine=str(res.meta.get("engine", "numpy")),
                      # the path this run used (a Python controller is always sampled, whatever the config asks)
                      command_path=res.meta.get("command_path"))
    # Serialized before the folder is created: a NaN metric is an error, not a half-written run.
    metrics_json = to_json({**prov, "metrics": m, "units": res.column_units()}, what="metrics.json")
    with atomic_dir(args.out) as tmp:
        res.to_csv(tmp / "timeseries.csv")
        (tmp / "metrics.json").write_text(metrics_json, encoding="utf-8")
        plot_panels({args.controller: res}, tmp / "panels.png",
                    title=f"{args.controller} on {args.road}", rattle_limit_m=cfg.vehicle.rattle_limit_m)
    print(f"wrote {args.out}/timeseries.csv, metrics.json, panels.png")
    worst = max(CORNERS, key=lambda c: m[f"peak_deflection_{c}"])
    print(f"peak deflection {m[f'peak_deflection_{worst}']:.4f} m at {worst} (limit {m['rattle_limit_m']} m),"
          f" bump-stop contacts {m['bumpstop_contacts_total']} (all corners),"
          f" RMS FR body accel {m['rms_body_accel_FR']:.3f} m/s^2")
    return 0


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="FILE", help="TOML file with [vehicle], [actuator], [arc],"
                   " [lqr], [backstepping] and [design] tables overriding the defaults (the paper's"
                   " Table 2/3; SI units; 'suspension config show' prints them all)")


def build_parser() -> argparse.ArgumentParser:
    from suspension.outputs import version

    parser = _Parser(prog="suspension", description="Design, simulate and compare active-suspension"
                     " controllers on a 7-DoF full car. All quantities are SI: m, s, N, kg, rad.")
    parser.add_argument("--version", action="version", version=f"suspension {version()}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("modes", help="natural frequencies, damping and dominant motion of the passive car",
                       description="Print the passive car's modes: undamped natural frequency (Hz),"
                       " damping ratio (as python-control's damp reports them) and the dominant motion of"
                       " each mode shape (heave, pitch, roll, wheel hop ...) with the share of the mode's"
                       " kinetic energy it holds (suspension.model.plant.mode_label).")
    _add_common(p)
    p.add_argument("--json", action="store_true",
                   help="print a JSON list of {frequency_hz, damping_ratio, label, share}")
    p.set_defaults(func=cmd_modes)

    p = sub.add_parser("simulate", help="simulate one controller on one road",
                       description="Simulate the full car and write timeseries.csv (SI units),"
                       " metrics.json and panels.png (the six panels of the paper's Fig. 3) to --out.")
    _add_common(p)
    p.add_argument("--controller", choices=CONTROLLERS, default="passive",
                   help="outer controller (default: passive)")
    p.add_argument("--inner", choices=INNER, default="ideal",
                   help="inner loop turning desired into actual force: ideal actuator, hydraulic"
                   " actuator under ARC (eq. 46) or under backstepping with nominal theta (default: ideal)."
                   " With the plant's theta equal to theta_nominal (the default) ARC and backstepping"
                   " track alike (the same forces to within a few N): ARC's adaptation and robust term"
                   " act only on a tracking error. To see them differ, give a mismatch in a --config"
                   " file, e.g. [actuator] theta = 5.306e11 (1.4 x theta_nominal); 'suspension"
                   " inner-loop tracking --theta-factor 1.4' compares them directly")
    p.add_argument("--design", metavar="FILE", help="design.json from 'suspension design' (fuzzy-hinf:"
                   " 16 rules), checked against this vehicle and re-certified on load; without it a design"
                   " is computed once and cached")
    p.add_argument("--preset", choices=PRESETS, default=None,
                   help=f"LMI preset of fuzzy-hinf/hinf when no --design is given (default: {DEFAULT_PRESET}:"
                   " Table 3's comfort rule, a clearance rule near the stops, the blend certified; paper:"
                   " Table 3 as printed; physical: bounds from the car, rho from the mild road)")
    p.add_argument("--road", required=True, help="mild | malevolent (1-cos bumps 0.03/0.12 m, 5 m long,"
                   " 10 m/s) | iso8608:A..H[,key=value,...], keys length_m (default: as long as the run),"
                   " dx_m, ramp_m, n_min, n_max (seed: --seed) | bump:height_m=..[,length_m,start_m,side] |"
                   " sine:amplitude_m=..[,wavelength_m,side] | step:height_m=..[,start_m,length_m,ramp_m,side]"
                   " (side: both, left, right; any kind may take speed_mps instead of --speed; each key once)"
                   " | a UTF-8 CSV file x_m,left_m,right_m that covers the run (0 to speed x duration)")
    p.add_argument("--speed", type=float, default=None, metavar="MPS",
                   help="vehicle speed in m/s (default: the road's own, 10 m/s)")
    p.add_argument("--seed", type=int, default=None, help="seed of a random (ISO 8608) road (default 0);"
                   " refused with any other road")
    p.add_argument("--duration", type=float, default=3.0, metavar="S", help="simulated time, s (default 3)")
    p.add_argument("--dt", type=float, default=1e-3, metavar="S", help="RK4 step, s (default 0.001)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created)")
    p.set_defaults(func=cmd_simulate)

    for extra in _EXTRA_COMMANDS:
        extra(sub)
    return parser


def cmd_design(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from suspension.design.files import save_design
    from suspension.design.solve import synthesize
    from suspension.outputs import check_out_file
    from suspension.registry import design_spec

    check_out_file(args.out, replaces="suspension-design/")  # a FILE; checked before the solve, not after it
    cfg = _config(args.config)
    spec = design_spec("fuzzy-hinf", cfg, args.preset)  # the preset, then the config's [design] overrides
    if args.per_rule_lyapunov:
        spec = replace(spec, common_lyapunov=False)
    if args.solver:
        spec = replace(spec, solver=args.solver)
    if args.fallback:
        spec = replace(spec, fallback=True)
    sys.stderr.write(f"solving the {spec.name} LMIs ({len(spec.rules)} rules)...\n")
    design = synthesize(cfg.vehicle, spec)
    save_design(design, args.out)
    cert = design.certificate
    print(f"gamma^2 = {design.gamma ** 2:.6g}  status {design.status}  solve {design.solve_time_s:.2f} s"
          f"  certified: {'yes' if design.certified else 'NO (' + ', '.join(cert['failed']) + ')'}")
    for name, chk in cert["checks"].items():
        fig = chk.get("figure")
        fig = f"{fig:.4g}" if isinstance(fig, float) else fig
        print(f"  {'pass' if chk['passed'] else 'FAIL'}  {name}: {fig}  {chk.get('where', '')}")
    blend = cert.get("blend")
    if blend and design.n_rules > 1:
        print(f"blend covered by the certificate: {'yes' if blend['covered'] else 'NO'}. Proves: {blend['proves']}."
              + (f" Does not prove: {blend['does_not_prove']}." if blend["does_not_prove"] else ""))
    if design.certified:
        print(f"wrote {args.out}")
        return 0
    print(f"wrote {args.out} for inspection only: it is NOT certified, so simulate, reproduce and sweeps"
          " refuse it (exit 1)")
    return 1


def _add_design(sub) -> None:
    p = sub.add_parser("design", help="solve the T-S fuzzy H-infinity LMIs and write design.json",
                       description="Solve LMIs (26)-(28) for the 16 rules of Table 1, check the result"
                       " independently (certificate) and write the gains, gamma, Lyapunov matrix,"
                       " realization and certificate as JSON. Exit 1 if not certified.")
    _add_common(p)
    p.add_argument("--preset", choices=PRESETS, default=DEFAULT_PRESET,
                   help=f"(default {DEFAULT_PRESET}) clearance: Table 3's comfort rule for corners far from"
                   " their stops, the comfort gain plus a strut spring and damper near them, the blend"
                   " certified by one Lyapunov matrix; paper: Table 3 as printed (gamma from filtered"
                   " road velocity); physical: rattle limit in m, actuator force limit in N, rho from the"
                   " mild road's energy; a --config [design] table overrides its fields ('suspension config"
                   " show' lists them)")
    p.add_argument("--per-rule-lyapunov", action="store_true",
                   help="one Q per rule, as the paper writes (PDC blends are then not certified)")
    p.add_argument("--solver", choices=("CLARABEL", "SCS"), help="SDP solver (default CLARABEL)")
    p.add_argument("--fallback", action="store_true", help="retry with SCS when Clarabel fails"
                   " (SCS is used anyway when Clarabel is not installed); the result is certified either way")
    p.add_argument("--out", required=True, metavar="FILE", help="design JSON to write")
    p.set_defaults(func=cmd_design)


_INNER_LOOP_OPTIONS = {  # option -> (analysis it belongs to, default)
    "theta_factor": ("tracking", 1.4), "road": ("tracking", "malevolent"), "controller": ("tracking", "fuzzy-hinf"),
    "preset": ("tracking", None), "design": ("tracking", None), "duration": ("tracking", 3.0),
    "masses": ("frequency", "1300,1500"), "law": ("frequency", "arc"),
}


def _options_of(args: argparse.Namespace, analysis: str) -> None:
    """An option of the other analysis is an error, not ignored; the unset ones get their defaults."""
    for name, (owner, default) in _INNER_LOOP_OPTIONS.items():
        value = getattr(args, name)
        if value is not None and owner != analysis:
            flag = "--" + name.replace("_", "-")
            raise ParameterError(f"{flag} = {value!r}: applies to the {owner} analysis only, not {analysis}")
        if value is None and owner == analysis and default is not None:
            setattr(args, name, default)


def cmd_inner_loop(args: argparse.Namespace) -> int:
    from suspension.analysis.innerloop import frequency_response, tracking_study
    from suspension.analysis.plots import plot_bode, plot_lines
    from suspension.outputs import atomic_dir, check_out_dir, provenance, to_json, write_table
    from suspension.validation import check_number

    check_out_dir(args.out)
    cfg = _config(args.config)
    _options_of(args, args.analysis)
    if args.analysis == "tracking":
        check_number("--theta-factor", args.theta_factor, lo=0.0, whole=True)
        check_number("--duration", args.duration, lo=0.0, unit="s", whole=True)
        ctrl = _controller(args, cfg)
        out = tracking_study(cfg, ctrl, theta_factor=args.theta_factor, road=args.road,
                             duration_s=args.duration)
        from suspension.model.road import preset

        prov = provenance(cfg, argv=args.argv, controller=args.controller, inner="arc, backstepping",
                          controller_obj=ctrl, road=preset(args.road), dt_s=1e-3, duration_s=args.duration,
                          engine="numpy")
        tracking_json = to_json({**prov, "theta_factor": args.theta_factor, "errors": out["errors"]},
                                what="tracking.json")
        with atomic_dir(args.out) as tmp:
            runs = out["runs"]
            t = runs["arc"].time_s
            cols = {"time_s": t, "force_desired_FR": runs["arc"]["force_desired"][:, 0, 0]}
            for law, res in runs.items():
                cols[f"force_{law}_FR"] = res["force"][:, 0, 0]
                cols[f"force_filtered_{law}_FR"] = res["force_filtered"][:, 0, 0]
            write_table(tmp / "tracking.csv", cols)
            (tmp / "tracking.json").write_text(tracking_json, encoding="utf-8")
            plot_lines(t, [{"desired": cols["force_desired_FR"], law: cols[f"force_{law}_FR"]}
                           for law in runs], [f"{law}, theta = {args.theta_factor:g} x nominal (FR)"
                                              for law in runs], "N", tmp / "tracking.png")
        for law, e in out["errors"].items():
            print(f"{law:>12}: RMS error {e['rms_error_filtered_n']:.2f} N against the command the inner loop"
                  f" tracks, {e['rms_error_n']:.2f} N against the desired force")
    else:
        if args.design is not None:
            raise ParameterError(f"--design = {args.design!r}: applies to the tracking analysis only")
        masses = _masses(args.masses)
        # the loop as configured and with the datasheet servo valve the cascade certificate checks
        lags = (cfg.actuator.valve_time_constant_s, cfg.actuator.datasheet_valve_time_constant_s)
        fr = frequency_response(cfg, masses_kg=masses, law=args.law, valve_lags_s=lags)
        with atomic_dir(args.out) as tmp:
            cols = {"freq_hz": fr["freq_hz"]}
            for label, (mag, ph) in fr["curves"].items():
                key = label.replace("m = ", "").replace(" kg", "kg").replace(", ", "_").replace(" ", "_")
                cols[f"magnitude_db_{key}"] = mag
                cols[f"phase_deg_{key}"] = ph
            write_table(tmp / "frequency.csv", cols)
            plot_bode(fr["freq_hz"], fr["curves"], tmp / "bode.png",
                      title=f"desired -> actual force, {args.law}, {fr['command_path']} command path")
        for label, (mag, ph) in fr["curves"].items():
            print(f"{label}: magnitude {mag.min():+.2f} .. {mag.max():+.2f} dB, phase down to {ph.min():.1f} deg")
    files = ("tracking.csv", "tracking.json", "tracking.png") if args.analysis == "tracking" \
        else ("frequency.csv", "bode.png")
    print(f"wrote {args.out.rstrip('/')}/{files[0]}, {', '.join(files[1:])}")
    return 0


def _masses(text: str) -> list[float]:
    """``--masses``: comma-separated finite sprung masses > 0 kg."""
    rule = "must be comma-separated sprung masses in kg, each a finite number > 0, e.g. 1300,1500"
    try:
        masses = [float(m) for m in text.split(",")]
    except ValueError:
        raise ParameterError(f"--masses = {text!r}: {rule}") from None
    if not masses or any(not (math.isfinite(m) and m > 0) for m in masses):
        raise ParameterError(f"--masses = {text!r}: {rule}")
    return masses


def _add_inner_loop(sub) -> None:
    p = sub.add_parser("inner-loop", help="inner-loop analyses: tracking (Fig. 6), frequency (Fig. 7)",
                       description="tracking: ARC against backstepping when the plant's theta is"
                       " --theta-factor times nominal, with the T-S fuzzy outer loop on --road; writes"
                       " tracking.csv/.json/.png. frequency: desired -> actual force by sine sweep"
                       " 0.1-10 Hz for each sprung mass; writes frequency.csv and bode.png.")
    p.add_argument("analysis", choices=("tracking", "frequency"))
    _add_common(p)
    p.add_argument("--theta-factor", type=float, default=None,
                   help="tracking: plant theta / nominal (default 1.4)")
    p.add_argument("--road", default=None, choices=("mild", "malevolent"),
                   help="tracking: the road (default malevolent)")
    p.add_argument("--controller", default=None, choices=CONTROLLERS,
                   help="tracking: the outer loop (default fuzzy-hinf)")
    p.add_argument("--preset", default=None, choices=PRESETS,
                   help=f"LMI preset of a fuzzy-hinf/hinf outer loop (default: {DEFAULT_PRESET})")
    p.add_argument("--design", metavar="FILE", help="design.json for a fuzzy-hinf/hinf outer loop (tracking)")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="tracking: the run, s (default 3)")
    p.add_argument("--masses", default=None, help="frequency: sprung masses in kg (default 1300,1500)")
    p.add_argument("--law", default=None, choices=("arc", "backstepping"),
                   help="frequency: the inner law (default arc)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created): tracking.csv/.json/.png"
                   " or frequency.csv and bode.png")
    p.set_defaults(func=cmd_inner_loop)


def cmd_reproduce(args: argparse.Namespace) -> int:
    from suspension.outputs import check_out_dir
    from suspension.paper.reproduce import reproduce

    check_out_dir(args.out)
    cfg = _config(args.config)
    from suspension.design import DesignCache

    rep = reproduce(cfg, args.out, quick=args.quick, design_path=args.design, cache=DesignCache.from_environment(),
                    progress=lambda m: print(m, flush=True), argv=args.argv)
    held = sum(c["holds"] for c in rep.claims)
    print(f"{held} of {len(rep.claims)} of the paper's claims hold here; see {args.out}/report.md")
    return 0


def _add_reproduce(sub) -> None:
    p = sub.add_parser("reproduce", help="the paper's comparison, figures and report in one run",
                       description="Design the T-S fuzzy H-infinity controller (paper preset, cached),"
                       " simulate passive, backstepping + ARC and T-S fuzzy + ARC on the mild and"
                       " malevolent bumps, run the inner-loop studies, and write fig3-fig7.png,"
                       " metrics.csv/.md, claims.json, report.md and a self-contained report.html.")
    _add_common(p)
    p.add_argument("--out", default="results/paper", metavar="DIR", help="output folder (default results/paper)")
    p.add_argument("--design", metavar="FILE", help="use this design.json instead of the cached design")
    p.add_argument("--quick", action="store_true", help="3-point frequency response (for tests)")
    p.set_defaults(func=cmd_reproduce)


def cmd_sweep(args: argparse.Namespace) -> int:
    from suspension.outputs import check_out_dir
    from suspension.studies.study import load_study
    from suspension.studies.sweep import ChunkFailed, check_dask_address, run_study

    # Everything is checked before study.json or chunks/ is written (run_study checks again and
    # reaches the Dask scheduler first).
    if args.workers is not None and args.workers < 1:
        raise ParameterError(f"--workers = {args.workers}: must be >= 1")
    check_out_dir(args.out)
    if args.dask is not None:
        check_dask_address(args.dask)
    study = load_study(args.study)  # every scenario validated
    print(f"{study.name}: {len(study.scenarios)} scenarios in {study.n_chunks} chunks", flush=True)
    try:
        path = run_study(study, args.out, executor="serial" if args.workers == 1 else "process",
                         workers=args.workers, dask=args.dask, progress=not args.no_progress, argv=args.argv,
                         log=lambda m: sys.stderr.write(m + "\n"))
    except ChunkFailed as exc:
        sys.stderr.write(f"suspension: error: {exc}\n")
        return 1
    print(f"wrote {path}, {path.with_suffix('.parquet')}, {path.parent / 'summary.png'}")
    return 0


def _add_sweep(sub) -> None:
    p = sub.add_parser("sweep", help="a grid or Monte Carlo study: one row a scenario, inputs and metrics",
                       description="Run STUDY.toml (see examples/ and suspension.studies.study) in chunks on a local"
                       " process pool (default), serially (--workers 1) or on Dask; write results.csv,"
                       " results.parquet and summary.png to --out. An interrupted run keeps its finished"
                       " chunks: run the same command again to complete it.")
    p.add_argument("study", help="study TOML file")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder: study.json, chunks/, results.csv,"
                   " results.parquet, summary.png (created; rerunning into it resumes the same study)")
    p.add_argument("--workers", type=int, default=None, help="processes (default: one per core; 1: serial)")
    p.add_argument("--dask", metavar="ADDRESS", help="a Dask scheduler address, or 'local' for a LocalCluster")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep)


def cmd_config(args: argparse.Namespace) -> int:
    from suspension.design.overrides import config_show_toml

    sys.stdout.write(config_show_toml(_config(args.config), args.preset))  # built whole first: a refusal prints nothing
    return 0


def _add_config(sub) -> None:
    p = sub.add_parser("config", help="show the effective configuration as TOML",
                       description="show: print the full effective configuration (--config over the"
                       " defaults) as TOML: every table and field, its value, unit and default, and"
                       " [design] with the --preset's spec fields as comments. Saved to a file it"
                       " is a config that loads back to the same values: a start for your own.")
    p.add_argument("action", choices=("show",), help="show: print the configuration")
    _add_common(p)
    p.add_argument("--preset", choices=PRESETS, default=DEFAULT_PRESET,
                   help=f"the preset whose design spec [design] shows as comments (default: {DEFAULT_PRESET})")
    p.set_defaults(func=cmd_config)



_COMPARE_OPTIONS = {"controllers": "--controllers", "design_path": "--design", "preset": "--preset"}


def cmd_compare(args: argparse.Namespace) -> int:
    from suspension.model.road import parse_road
    from suspension.outputs import check_out_dir, provenance
    from suspension.simulation.metrics import check_sample_rate
    from suspension.studies.compare import compare, parse_controllers, write_comparison

    # Everything that can be refused is refused before a design is solved or a run starts.
    check_out_dir(args.out)
    names = parse_controllers(args.controllers, "--controllers")
    check_sample_rate(args.dt, "--dt")
    cfg = _config(args.config)
    if args.seed is not None and not str(args.road).strip().startswith("iso8608"):
        raise ParameterError(f"--seed = {args.seed}: applies to a random road (iso8608:...) only, not"
                             f" --road {args.road}")
    road = parse_road(args.road, speed_mps=args.speed, seed=0 if args.seed is None else args.seed,
                      duration_s=args.duration)
    road.check_run(args.duration, args.dt, cfg.vehicle.a_m + cfg.vehicle.b_m)
    from suspension.design import DesignCache

    bars: dict = {}

    def on_block(name: str, done: int, total: int) -> None:
        bars.setdefault(name, _progress(f"simulate {name}"))(done, total)

    cmp = compare(cfg, names, road, args.inner, duration_s=args.duration, dt_s=args.dt, design_path=args.design,
                  preset=args.preset, cache=DesignCache.from_environment(), on_solve=_note_solve,
                  on_block=on_block, option_names=_COMPARE_OPTIONS)
    shas = {n: getattr(c, "design_sha256", None) for n, c in cmp.controller_objects.items()}
    used = {n: s for n, s in shas.items() if s is not None}
    prov = provenance(cfg, argv=args.argv, controller=",".join(names), inner=args.inner,
                      design_sha256=next(iter(used.values())) if len(used) == 1 else None, road=road,
                      dt_s=args.dt, duration_s=args.duration,
                      engine=",".join(dict.fromkeys(str(r.meta.get("engine")) for r in cmp.runs.values())),
                      design_sha256_by_controller=used)
    written = write_comparison(cmp, args.out, provenance=prov, rattle_limit_m=cfg.vehicle.rattle_limit_m,
                               road_label=args.road)
    print(f"wrote {args.out.rstrip('/')}/{written[0]}, {', '.join(written[1:])}")
    width = max(len(n) for n in names)
    for row in cmp.table:
        ratio = max(row[f"peak_deflection_ratio_{c}"] for c in CORNERS)
        print(f"{row['controller']:>{width}}: RMS FR body accel {row['rms_body_accel_FR']:.3f} m/s^2,"
              f" Wk RMS {row['wk_rms_body_accel_FR']:.3f} m/s^2, peak deflection / limit {ratio:.2f},"
              f" bump-stop contacts {row['bumpstop_contacts_total']}, RMS FR force {row['rms_force_FR']:.0f} N")
    return 0


def _add_compare(sub) -> None:
    p = sub.add_parser("compare", help="several controllers side by side on one road, one inner loop",
                       description="Run each of --controllers alone on the same --road through the same"
                       " --inner loop (each run is what 'suspension simulate' runs) and write to --out:"
                       " metrics.csv (one row per controller: controller, then every metric of"
                       " metrics.json), metrics.md, panels.png (the six panels, one colour per controller),"
                       " compare.json (provenance and metrics) and, for a random road (iso8608), psd.png"
                       " (FR body-acceleration PSD per controller, Welch, with the ISO 2631-1 Wk gain) and"
                       " psd.csv.")
    _add_common(p)
    p.add_argument("--controllers", required=True, metavar="LIST",
                   help=f"comma-separated outer controllers, each once, any of: {', '.join(CONTROLLERS)}")
    p.add_argument("--inner", choices=INNER, default="ideal",
                   help="the one inner loop of every controller: ideal actuator, hydraulic actuator under ARC"
                   " or under backstepping (default: ideal)")
    p.add_argument("--design", metavar="FILE", help="design.json from 'suspension design': used by the listed"
                   " controller whose rule count it holds (fuzzy-hinf: 16, hinf: 1); without it designs come"
                   " from the cache (computed once)")
    p.add_argument("--preset", choices=("paper", "physical"), default=None,
                   help="LMI preset of the listed fuzzy-hinf/hinf without --design (default: paper, Table 3)")
    p.add_argument("--road", required=True, help="as for 'suspension simulate --road': mild | malevolent |"
                   " iso8608:A..H[,key=value,...] | bump:/sine:/step:key=value,... | a CSV file x_m,left_m,right_m")
    p.add_argument("--speed", type=float, default=None, metavar="MPS",
                   help="vehicle speed in m/s (default: the road's own, 10 m/s)")
    p.add_argument("--seed", type=int, default=None, help="seed of a random (ISO 8608) road (default 0);"
                   " refused with any other road")
    p.add_argument("--duration", type=float, default=3.0, metavar="S", help="simulated time, s (default 3)")
    p.add_argument("--dt", type=float, default=1e-3, metavar="S", help="RK4 step, s (default 0.001)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created): metrics.csv, metrics.md,"
                   " panels.png, compare.json, and psd.png, psd.csv for a random road")
    p.set_defaults(func=cmd_compare)



#: The controllers whose linear closed loop ``frequency`` draws (state feedback; backstepping is not linear).
_FREQUENCY_CONTROLLERS = ("passive", "lqr", "hinf", "fuzzy-hinf")


def cmd_frequency(args: argparse.Namespace) -> int:
    from suspension.analysis.frequency import OUTPUTS, UNITS, check_frequency_options, frequency_response
    from suspension.analysis.plots import plot_frequency
    from suspension.model.plant import modes
    from suspension.outputs import atomic_dir, check_out_dir, provenance, to_json, write_table

    check_out_dir(args.out)
    fmin, fmax, points = check_frequency_options(args.fmin_hz, args.fmax_hz, args.points, args.input)
    cfg = _config(args.config)
    controller = _controller(args, cfg)  # refuses --design/--preset where they do not apply
    opts = {"input_corner": args.input, "fmin_hz": fmin, "fmax_hz": fmax, "points": points}
    passive = frequency_response(cfg.vehicle, **opts)
    if args.controller == "passive":
        fr = passive
    else:
        gains = controller.gains
        many = gains.shape[0] > 1
        fr = frequency_response(cfg.vehicle, gains, names=None if many else (args.controller,),
                                rules=controller.rules if many else None, **opts)
    mode_rows = modes(cfg.vehicle)
    loops = []
    for j, name in enumerate(fr.loops):
        entry = {"name": name, "peaks": fr.peaks(j),
                 "least_damping_ratio": float(min(-p.real / abs(p) for p in fr.poles[j]))}
        if fr.rules is not None:
            entry["rule"], entry["lambda"] = j + 1, fr.rules[j].astype(int).tolist()
        loops.append(entry)
    prov = provenance(cfg, argv=args.argv, controller=args.controller, inner="ideal (linear, no saturation)",
                      controller_obj=controller, design_path=args.design, input_corner=args.input,
                      fmin_hz=fmin, fmax_hz=fmax, points=points)
    summary = to_json({**prov, "units": {name: UNITS[name.rsplit("_", 1)[0]] for name in OUTPUTS},
                       "loops": loops, "passive_peaks": passive.peaks(), "modes": mode_rows},
                      what="frequency.json")
    with atomic_dir(args.out) as tmp:
        write_table(tmp / "frequency.csv", fr.table())
        (tmp / "frequency.json").write_text(summary, encoding="utf-8")
        plot_frequency(fr, tmp / "frequency.png", reference=None if args.controller == "passive" else passive,
                       modes=mode_rows, title=f"{args.controller}: linear closed loop, ideal actuator")
    print(f"wrote {args.out.rstrip('/')}/frequency.csv, frequency.json, frequency.png")
    key = f"body_accel_{args.input}"
    peaks = [fr.peaks(j)[key] for j in range(len(fr.loops))]
    rows = [("passive", passive.peaks()[key])]
    if args.controller != "passive" and len(peaks) == 1:
        rows.append((args.controller, peaks[0]))
    for name, pk in rows:
        print(f"{name}: peak {key} {pk['peak']:.4g} (m/s^2)/m at {pk['at_hz']:.3g} Hz")
    if len(peaks) > 1:
        lo, hi = (min(range(len(peaks)), key=lambda j: s * peaks[j]["peak"]) for s in (1, -1))
        print(f"{args.controller}, {len(peaks)} rules: peak {key} (m/s^2)/m from {peaks[lo]['peak']:.4g} (rule"
              f" {lo + 1}) to {peaks[hi]['peak']:.4g} (rule {hi + 1}); every rule's peaks are in frequency.json")
    return 0


def _add_frequency(sub) -> None:
    p = sub.add_parser("frequency", help="frequency response of the linear closed loop to the road at one corner",
                       description="The linear closed loop of --controller with an ideal actuator (no"
                       " saturation), driven by road displacement at the --input corner only: writes"
                       " frequency.csv (frequency_hz, then body_accel_<C> in (m/s^2)/m, deflection_<C> and"
                       " tyre_deflection_<C> in m/m for C in FR FL RR RL, each magnitude under its name and"
                       " its phase as <name>_phase_deg; a fuzzy design: one block of rows per rule, column"
                       " rule first), frequency.json (provenance, peaks, modes) and frequency.png (magnitude"
                       " in dB, passive dashed, body and wheel-hop modes marked; a fuzzy design's 16 rules"
                       " coloured by their number of deflection-weighted corners).")
    _add_common(p)
    p.add_argument("--controller", choices=_FREQUENCY_CONTROLLERS, default="passive",
                   help="state-feedback outer controller (default: passive); fuzzy-hinf is drawn rule by rule")
    p.add_argument("--input", choices=CORNERS, default="FR",
                   help="the corner whose road moves; the other three are held at zero (default: FR)")
    p.add_argument("--fmin-hz", type=float, default=0.1, metavar="HZ", help="lowest frequency, Hz (default 0.1)")
    p.add_argument("--fmax-hz", type=float, default=30.0, metavar="HZ", help="highest frequency, Hz (default 30)")
    p.add_argument("--points", type=int, default=400, metavar="N",
                   help="log-spaced frequencies, 2 to 100000 (default 400)")
    p.add_argument("--design", metavar="FILE", help="design.json from 'suspension design' (fuzzy-hinf: 16 rules,"
                   " hinf: 1), checked and re-certified on load; without it the preset's design is computed"
                   " once and cached")
    p.add_argument("--preset", choices=("paper", "physical"), default=None,
                   help="LMI preset of fuzzy-hinf/hinf when no --design is given (default: paper)")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="output folder (created): frequency.csv, frequency.json, frequency.png")
    p.set_defaults(func=cmd_frequency)


_EXTRA_COMMANDS: list = [_add_design, _add_inner_loop, _add_reproduce, _add_sweep, _add_compare, _add_frequency,
                         _add_config]


def main(argv: list[str] | None = None) -> int:
    """Run the ``suspension`` command line (``suspension --help`` lists the commands).

    Parameters
    ----------
    argv : list of str, optional
        The arguments without the program name; default ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit code: 0 done, 2 a bad input (one line ``suspension: error: ...`` on stderr, no
        output written), 1 a run with no true result (it diverged), 130 interrupted.

    Examples
    --------
    >>> main(["modes"])  # doctest: +ELLIPSIS
    mode  frequency (Hz)  damping ratio  dominant motion (energy share)
       1           1.055          0.190  heave (0.87)
    ...
    0
    >>> main(["simulate", "--road", "mild", "--dt", "0", "--out", "/tmp/never-written"])
    2
    """
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    args.argv = argv  # recorded in every output's provenance
    try:
        return args.func(args)
    except (ParameterError, MissingDependencyError) as exc:
        sys.stderr.write(f"suspension: error: {_one_line(exc)}\n")
        return 2
    except SimulationError as exc:  # a run with no true result: reported, never written as numbers
        sys.stderr.write(f"suspension: error: {_one_line(exc)}\n")
        return 1
    except KeyboardInterrupt as exc:  # a sweep says what it kept; everything else writes atomically
        sys.stderr.write(f"suspension: {_one_line(exc) or 'interrupted; nothing was written'}\n")
        return 130


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())  # a message with a newline in it is still one line


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
