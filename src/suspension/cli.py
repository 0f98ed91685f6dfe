"""The ``suspension`` command line.

Every bad input ends in one line ``suspension: error: ...`` on stderr and exit code 2, with no
output files written: each command checks its ``--out`` (:mod:`suspension.outputs`) and its other
inputs before any work, and writes through :func:`suspension.outputs.atomic_dir`.
"""

from __future__ import annotations

import argparse
import math
import shlex
import signal
import sys
import time
from contextlib import contextmanager

from suspension.exceptions import MissingDependencyError, OutputError, ParameterError, SimulationError
from suspension.model.params import CORNERS, Config, load_config

__all__ = ["main"]

from suspension.design.presets import DEFAULT_PRESET, PRESETS  # noqa: E402  (names only)
from suspension.registry import CONTROLLERS, INNER  # noqa: E402  (names only; no heavy imports)


class _HelpFormatter(argparse.HelpFormatter):
    """argparse's formatter, but a help text's own line breaks are kept and a long word (a road spec)
    is never broken across lines."""

    def _split_lines(self, text: str, width: int) -> list[str]:
        import textwrap

        return [line for para in text.split("\n")
                for line in (textwrap.wrap(" ".join(para.split()), width, break_long_words=False,
                                           break_on_hyphens=False) or [""])]


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", _HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str):  # argparse's own errors: one line, exit 2
        self.exit(2, f"suspension: error: {message}\n")


def _number(option: str, integer: bool = False):
    """The argparse ``type`` of a numeric option: the one number reader
    (:func:`suspension.validation.parse_number`: no ``1_0``, nothing beyond a float, no denormal),
    refusing in argparse's one line ``argument --dt: '1_0': must be ...``."""
    from suspension.validation import parse_number

    def parse(text: str):
        if not integer and text.strip().lower().lstrip("+-") in ("nan", "inf", "infinity"):
            return float(text)  # the command's own check refuses it, naming the option (--dt = nan: ...)
        try:
            return parse_number(option, text, integer=integer)
        except ParameterError as exc:
            msg = str(exc)
            raise argparse.ArgumentTypeError(msg[len(option) + 3:] if msg.startswith(option + " = ") else msg) from None
    parse.__name__ = "whole number" if integer else "number"
    return parse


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


def _quiet(args: argparse.Namespace) -> bool:
    return bool(getattr(args, "quiet", False))


def _info(args: argparse.Namespace, text: str, err: bool = False) -> None:
    """An info line (what was written, a summary): stdout, or stderr when ``err``; none with --quiet.

    The results a command is asked for (``modes``' table, ``--json``) are printed, not info.
    """
    if not _quiet(args):
        print(text, file=sys.stderr if err else sys.stdout, flush=True)


def _solve_note(args: argparse.Namespace, controllers=("fuzzy-hinf",)):
    """The line before a design is solved: which of the command's designs (one per listed design
    controller, in order) it is: ``solving design 2 of 2 (balanced, hinf; ...) ...``."""
    from suspension.registry import DESIGN_RULES

    listed = [c for c in dict.fromkeys(controllers) if c in DESIGN_RULES]

    def note(spec) -> None:
        name = {DESIGN_RULES[c]: c for c in listed}.get(len(spec.rules), "fuzzy-hinf" if len(spec.rules) > 1
                                                           else "hinf")
        k, total = (listed.index(name) + 1, len(listed)) if name in listed else (1, 1)
        _info(args, f"solving design {k} of {total} ({spec.name}, {name}; once: it is cached afterwards) ...",
              err=True)
    return note


def _compile_note(args: argparse.Namespace, paths, n: int = 1) -> None:
    """Say so before a run whose compiled kernels are not in numba's cache yet (a first run waits for them)."""
    from suspension.simulation.engine import FIRST_COMPILE_TEXT, kernels_cached

    if kernels_cached(sorted(set(paths)), n) is False:
        _info(args, f"compiling the simulation kernels ({FIRST_COMPILE_TEXT}) ...", err=True)


def _paths_of(names) -> set[str]:
    """The compiled drivers the named controllers run on (engine.kernel_path): backstepping is the one
    Python outer controller of the registry, stepped; the others are state feedback, fused."""
    return {"stepped" if n == "backstepping" else "fused" for n in names}


#: How messages name a scenario's fields: the CLI's flags.
_CLI_NAMES = {"duration_s": "--duration", "dt_s": "--dt", "road": "--road", "speed_mps": "--speed", "seed": "--seed",
              "inner": "--inner", "format": "--format", "decimate": "--decimate", "animate": "--animate",
              "animate_exaggeration": "--animate-exaggeration", "controller": "--controller",
              "design_path": "--design", "preset": "--preset", "controllers": "--controllers"}


def _choice(args: argparse.Namespace):
    """The :class:`~suspension.scenario.ControllerChoice` of ``--controller``, ``--design``, ``--preset``,
    the flags checked first (the messages name them)."""
    from suspension.registry import DESIGN_RULES
    from suspension.scenario import ControllerChoice

    name = args.controller
    if name not in DESIGN_RULES:
        for option, value in (("--design", args.design), ("--preset", args.preset)):
            if value is not None:
                raise ParameterError(f"{option} = {str(value)!r}: --controller {name} takes no LMI design;"
                                     f" only {' and '.join(DESIGN_RULES)} do")
    if args.design is not None and args.preset is not None:
        raise ParameterError(f"--preset = {args.preset!r} with --design = {str(args.design)!r}: a design file"
                             " carries its own preset; give one or the other")
    return ControllerChoice(name, label=name, preset=args.preset, design_path=args.design)


def _controller(args: argparse.Namespace, cfg, choice=None):
    """The outer controller of ``--controller``, ``--design``, ``--preset``: the CLI's "load the
    file or get the preset from the cache" (:func:`suspension.scenario.build_controller`; the cache
    from ``$SUSPENSION_CACHE`` or ~/.cache/suspension)."""
    from suspension.scenario import build_controller

    choice = _choice(args) if choice is None else choice
    cache = None
    if choice.takes_design:
        from suspension.design import DesignCache  # only a design controller loads the design layer

        cache = DesignCache.from_environment()
    return build_controller(choice, cfg, cache=cache, on_solve=_solve_note(args, [choice.name]),
                            option_names=_CLI_NAMES)


def _scenario(args: argparse.Namespace, cfg: Config, controller, outputs=None):
    """The run's :class:`~suspension.scenario.Scenario` from the command line: every field checked,
    before any design or run (the messages name the flags)."""
    from suspension.scenario import make_scenario

    return make_scenario(cfg, controller=controller, inner=args.inner, road=args.road, speed_mps=args.speed,
                         seed=args.seed, duration_s=args.duration, dt_s=args.dt, outputs=outputs,
                         option_names=_CLI_NAMES)


LOG_PROGRESS_EVERY_S = 10.0  # a progress line at most this often when stderr is a log


def _progress(label: str, quiet: bool = False):
    """A progress callback for steps longer than a second (stderr, so --json stays clean).

    On a terminal one line is rewritten in place; to a log or a pipe a whole line is written at
    most every ``LOG_PROGRESS_EVERY_S`` and at the end, never a carriage return. ``quiet``: none.
    """
    if quiet:
        return lambda done, total: _check_signals()
    start = time.perf_counter()
    last = [start]
    tty = sys.stderr.isatty()

    def cb(done: int, total: int) -> None:
        _check_signals()  # a safe point: a swallowed SIGTERM stops the run here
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
    from suspension.outputs import to_json

    rows = modes(_config(args.config).vehicle)
    if args.json:  # strict JSON: a NaN is an error (exit 1), never printed
        sys.stdout.write(to_json(rows, what="modes --json"))
    else:
        print(f"{'mode':>4} {'frequency (Hz)':>15} {'damping ratio':>14}  {'dominant motion (energy share)'}")
        for i, r in enumerate(rows, 1):
            print(f"{i:>4} {r['frequency_hz']:>15.3f} {r['damping_ratio']:>14.3f}  {r['label']} ({r['share']:.2f})")
    return 0


def cmd_simulate(args: argparse.Namespace) -> int:
    from suspension.analysis.plots import colour_of, config_note, plot_panels, road_title, system_label
    from suspension.outputs import atomic_dir, check_out_dir, provenance, to_json
    from suspension.scenario import Outputs
    from suspension.simulation.metrics import metrics
    from suspension.simulation.names import units_of

    # parse -> scenario -> run -> write: everything that can be refused is refused before the run
    check_out_dir(args.out)
    cfg = _config(args.config)
    outputs = Outputs(args.format, args.decimate, args.animate, args.animate_exaggeration)
    sc = _scenario(args, cfg, _choice(args), outputs)  # the road is sized to and checked for this run here
    controller = _controller(args, sc.controller_config, sc.controller)  # the (possibly slow) design last
    road = sc.road
    from suspension.simulation.engine import kernel_path  # numba: only once nothing was refused

    _compile_note(args, [kernel_path(controller)])
    res = sc.run(controller, on_block=_progress("simulate", _quiet(args)))
    m = metrics(res)  # on every sample: --decimate thins the written time series only
    prov = provenance(cfg, argv=args.argv, controller=args.controller, inner=args.inner, controller_obj=controller,
                      design_path=args.design, road=road, dt_s=args.dt, duration_s=args.duration,
                      design_certified_for_plant=sc.design_certified_for_plant,
                      engine=str(res.meta.get("engine", "numpy")),
                      # the path this run used (a Python controller is always sampled, whatever the config asks)
                      command_path=res.meta.get("command_path"),
                      timeseries={"file": f"timeseries.{args.format}", "format": args.format,
                                  "decimate": args.decimate, "sample_interval_s": args.dt * args.decimate,
                                  "units": res.column_units()})
    # Serialized before the folder is created: a NaN metric is an error, not a half-written run.
    # "units": every metric's, from the one table of names (suspension.simulation.names)
    metrics_json = to_json({**prov, "metrics": m, "units": units_of(m, res.units)}, what="metrics.json")
    files = [f"timeseries.{args.format}", "metrics.json", "panels.png"]
    with atomic_dir(args.out) as tmp:
        res.decimated(args.decimate).write(tmp / files[0], args.format, provenance=prov)
        (tmp / "metrics.json").write_text(metrics_json, encoding="utf-8")
        label = system_label(args.controller, controller, args.inner, design_file=args.design)
        plot_panels({label: res}, tmp / "panels.png",
                    title=f"{label} on {road_title(road, args.road)}{config_note(args.config)}",
                    rattle_limit_m=cfg.vehicle.rattle_limit_m, colours={label: colour_of(args.controller)})
        if args.animate is not None:
            from suspension.analysis.animation import animate

            files.append(f"animation.{args.animate}")
            animate(res, cfg.vehicle, road, tmp / files[-1], fmt=args.animate, exaggeration=args.animate_exaggeration,
                    title=f"{label} on {road_title(road, args.road)}{config_note(args.config)}")
    if args.json:  # the result on stdout, nothing else there; the info lines go to stderr
        print(metrics_json)
    _info(args, f"wrote {args.out.rstrip('/')}/{files[0]}, {', '.join(files[1:])}", err=args.json)
    worst = max(CORNERS, key=lambda c: m[f"peak_deflection_{c}"])
    _info(args, f"peak deflection {m[f'peak_deflection_{worst}']:.4f} m at {worst} (limit {m['rattle_limit_m']} m),"
          f" bump-stop contacts {m['bumpstop_contacts_total']} (all corners),"
          f" RMS FR body accel {m['rms_body_accel_FR']:.3f} m/s^2", err=args.json)
    return 0


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="FILE", help="TOML file with [vehicle], [actuator], [arc],"
                   " [lqr], [backstepping] and [design] tables overriding the defaults (the paper's"
                   " Table 2/3; SI units; 'suspension config show' prints them all; default: no file,"
                   " the defaults)")


QUIET_HELP = "no progress or info lines on stdout/stderr (errors are still reported; default: off)"


PRESET_HELP = (f"design preset of fuzzy-hinf/hinf when no --design is given (default: {DEFAULT_PRESET}; balanced:"
               " H2 comfort and clearance gains on ISO roads derived from the car, at the passive car's road"
               " holding, the blend certified; clearance: Table 3's comfort rule plus a strut near the stops;"
               " paper: Table 3 as printed; physical: bounds from the car, rho from the mild road)")


def _add_preset(p: argparse.ArgumentParser, help_text: str = PRESET_HELP) -> None:
    """``--preset``, the same choices and default wherever a command takes a design."""
    p.add_argument("--preset", choices=PRESETS, default=None, help=help_text)


def _add_run_options(p: argparse.ArgumentParser) -> None:
    """``--road``, ``--speed``, ``--seed``, ``--duration`` and ``--dt``: one road and run, for
    ``simulate`` and ``compare`` alike."""
    p.add_argument("--road", required=True, metavar="SPEC", help="required, no default."
                   "\nmild | malevolent: 1-cos bumps 0.03 / 0.12 m high, 5 m long, starting 1 m ahead of"
                   " the front axle, 10 m/s."
                   "\niso8608:A..H[,key=value,...]: a random ISO 8608 road (seed: --seed), keys length_m"
                   " (m, default: as long as the run), dx_m (grid step, m, default 0.02), ramp_m (m over"
                   " which it fades in from level, default 20), n_min, n_max (band, cycle/m, default"
                   " 0.011, 10)."
                   "\nbump:height_m=H[,length_m=5,start_m=1,side=both]: one 1-cos bump (height_m < 0: a dip)."
                   "\nsine:amplitude_m=A[,wavelength_m=10,side=both]: a sine from x = 0."
                   "\nstep:height_m=H[,start_m=1,length_m=0,ramp_m=0.05,side=both]: a step (height_m < 0: a"
                   " pothole) whose edges are half-cosine ramps ramp_m long, back to 0 after length_m"
                   " (0: never)."
                   "\nKeys: start_m = where the feature begins, m ahead of the front axle at t = 0;"
                   " side = the track carrying it, both | left (FL, RL) | right (FR, RR), the other"
                   " flat; any kind may take speed_mps (m/s) instead of --speed; each key once."
                   "\nOr a UTF-8 CSV file with columns x_m,left_m,right_m (m) that covers the run"
                   " (0 to speed x duration)")
    p.add_argument("--speed", type=_number("--speed"), default=None, metavar="MPS",
                   help="vehicle speed in m/s (default: the road's own, 10 m/s)")
    p.add_argument("--seed", type=_number("--seed", integer=True), default=None,
                   help="seed of a random (ISO 8608) road, a whole"
                   " number >= 0 (default 0); refused with any other road")
    p.add_argument("--duration", type=_number("--duration"), default=3.0, metavar="S",
                   help="simulated time, s (default 3), a whole number of --dt steps")
    p.add_argument("--dt", type=_number("--dt"), default=1e-3, metavar="S", help="RK4 step, s (default 0.001;"
                   " at most 0.004 for the ISO 2631-1 weighting)")


def _add_quiet(parser: argparse.ArgumentParser, top: bool = True) -> None:
    """``--quiet`` on ``parser`` and every (sub)command under it, so it may go before or after the
    command name; below the top its default is SUPPRESS, so a subcommand never resets it."""
    if "--quiet" not in parser._option_string_actions:
        parser.add_argument("--quiet", "-q", action="store_true", default=False if top else argparse.SUPPRESS,
                            help=QUIET_HELP)
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in action.choices.values():
                _add_quiet(child, top=False)


class _VersionAction(argparse.Action):
    """``--version``: the installed version, looked up only when asked for (importlib.metadata is a
    tenth of a second of every start-up otherwise)."""

    def __init__(self, option_strings, dest, **kwargs) -> None:
        super().__init__(option_strings, dest, nargs=0, help="show program's version number and exit")

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        from suspension.outputs import version

        sys.stdout.write(f"suspension {version()}\n")
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="suspension", description="Design, simulate and compare active-suspension"
                     " controllers on a 7-DoF full car. All quantities are SI: m, s, N, kg, rad.")
    parser.add_argument("--version", action=_VersionAction)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("modes", help="natural frequencies, damping and dominant motion of the passive car",
                       description="Print the passive car's modes: undamped natural frequency (Hz),"
                       " damping ratio (as python-control's damp reports them) and the dominant motion of"
                       " each mode shape (heave, pitch, roll, wheel hop ...) with the share of the mode's"
                       " kinetic energy it holds (suspension.model.plant.mode_label).")
    _add_common(p)
    p.add_argument("--json", action="store_true",
                   help="print a JSON list of {frequency_hz, damping_ratio, label, share} instead of the table"
                   " (default: off)")
    p.set_defaults(func=cmd_modes)

    p = sub.add_parser("simulate", help="simulate one controller on one road",
                       description="Simulate the full car and write timeseries.csv (SI units; or .npz,"
                       " .parquet with --format), metrics.json and panels.png (the six panels of the"
                       " paper's Fig. 3) to --out, and animation.gif with --animate.")
    _add_common(p)
    p.add_argument("--controller", choices=CONTROLLERS, default="passive",
                   help=f"outer controller, one of {', '.join(CONTROLLERS)} (default: passive)")
    p.add_argument("--inner", choices=INNER, default="ideal",
                   help="inner loop turning desired into actual force: ideal actuator, hydraulic"
                   " actuator under ARC (eq. 46) or under backstepping with nominal theta (default: ideal)."
                   " With the plant's theta equal to theta_nominal (the default) ARC and backstepping"
                   " track alike (the same forces to within a few N): ARC's adaptation and robust term"
                   " act only on a tracking error. To see them differ, give a mismatch in a --config"
                   " file, e.g. [actuator] theta = 5.306e11 (1.4 x theta_nominal); 'suspension"
                   " inner-loop tracking --theta-factor 1.4' compares them directly")
    p.add_argument("--design", metavar="FILE", help="design.json from 'suspension design' (fuzzy-hinf:"
                   " 16 rules, hinf: 1 rule), checked against this vehicle and re-certified on load (default:"
                   " none; the --preset design is computed once and cached in $SUSPENSION_CACHE)")
    _add_preset(p)
    _add_run_options(p)
    p.add_argument("--format", choices=("csv", "npz", "parquet"), default="csv",
                   help="time-series file: timeseries.csv (one column per signal and corner, SI units),"
                   " .npz (numpy: time_s and one (T, 1, 4) or (T, 1) array per signal, units and provenance"
                   " in its __header__) or .parquet (pyarrow: units in each field's metadata, provenance in"
                   " the table's) (default: csv)")
    p.add_argument("--decimate", type=_number("--decimate", integer=True), default=1, metavar="N",
                   help="write every N-th sample of the"
                   " time series, N a whole number >= 1 (default: 1, every sample); the metrics and"
                   " panels use every sample, metrics.json records N")
    p.add_argument("--json", action="store_true", help="print metrics.json (provenance, metrics, units) on"
                   " stdout and nothing else there; the info lines go to stderr (default: off)")
    p.add_argument("--animate", nargs="?", const="gif", default=None, choices=("gif", "mp4"),
                   help="also write animation.gif (the default when no value is given) or animation.mp4"
                   " (needs ffmpeg): side and rear views of body and wheels over the road, 25 frames per"
                   " simulated second, rattle limits marked (default: no animation)")
    p.add_argument("--animate-exaggeration", type=_number("--animate-exaggeration"), default=None, metavar="K",
                   help="factor on every vertical motion in the animation, > 0 and <= 1000 (default: chosen"
                   " from the run, 1 to 100, shown on the figure)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder, required (created; an earlier"
                   " run's outputs in it are replaced, its other outputs removed, files no run wrote kept)")
    p.set_defaults(func=cmd_simulate)

    for extra in _EXTRA_COMMANDS:
        extra(sub)
    _add_quiet(parser)
    return parser


def cmd_design(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from suspension.design import DesignCache
    from suspension.design.files import design_text, is_design_file, save_design
    from suspension.design.solve import synthesize
    from suspension.outputs import check_out_file
    from suspension.registry import design_spec

    # a FILE; checked before the solve, not after it (main holds it, with room reserved for it)
    check_out_file(args.out, replaces=is_design_file, replaces_what="suspension-design")
    cfg = _config(args.config)
    spec = design_spec("fuzzy-hinf", cfg, args.preset)  # the preset, then the config's [design] overrides
    if args.per_rule_lyapunov:
        spec = replace(spec, common_lyapunov=False)
    if args.solver:
        spec = replace(spec, solver=args.solver)
    if args.fallback:
        spec = replace(spec, fallback=True)
    # the same design cached or shipped: checked against the vehicle, re-certified and written, not solved
    cache = DesignCache.from_environment()
    design = None if args.no_cache else cache.lookup(cfg.vehicle, spec, uncertified_ok=True)
    solved = design is None
    if not solved:
        shipped = cache.shipped_path_for(cfg.vehicle, spec)
        where = "shipped with the package" if shipped and design.source_path == str(shipped) else "from the cache"
        _info(args, f"the {spec.name} design {where} ({design.source_path}), checked against the vehicle and"
              " re-certified; not solved again (--no-cache solves it)", err=True)
    else:
        _info(args, f"solving the {spec.name} LMIs ({len(spec.rules)} rules)...", err=True)
        design = synthesize(cfg.vehicle, spec)
    text = design_text(design) if solved else _verified_bytes(design)
    if getattr(args, "claim", None) is not None:
        args.claim.write_text(text)
    elif solved:
        save_design(design, args.out)
    else:
        from suspension.outputs import atomic_write_text

        atomic_write_text(args.out, text)
    if solved and design.certified and not args.no_cache:
        cache.store(design)  # the next run of any command finds it
    cert = design.certificate
    _info(args, f"gamma^2 = {design.gamma ** 2:.6g}  status {design.status}  solve {design.solve_time_s:.2f} s"
          f"{'' if solved else ' (when it was solved)'}"
          f"  certified: {'yes' if design.certified else 'NO (' + ', '.join(cert['failed']) + ')'}")
    for name, chk in cert["checks"].items():
        fig = chk.get("figure")
        fig = f"{fig:.4g}" if isinstance(fig, float) else fig
        _info(args, f"  {'pass' if chk['passed'] else 'FAIL'}  {name}: {fig}  {chk.get('where', '')}")
    blend = cert.get("blend")
    if blend and design.n_rules > 1:
        _info(args, f"blend covered by the certificate: {'yes' if blend['covered'] else 'NO'}."
              f" Proves: {blend['proves']}."
              + (f" Does not prove: {blend['does_not_prove']}." if blend["does_not_prove"] else ""))
    if design.certified:
        _info(args, f"wrote {args.out}")
        return 0
    # why the exit code is 1: said even with --quiet (on stderr then)
    print(f"wrote {args.out} for inspection only: it is NOT certified, so simulate, reproduce and sweeps"
          " refuse it (exit 1)", file=sys.stderr if _quiet(args) else sys.stdout)
    return 1


def _verified_bytes(design) -> str:
    """The text of the file a cached or shipped ``design`` was loaded (and verified) from, as it is: the
    written file is that file (same sha256); its text as :func:`design_text` makes it when the file has
    changed since it was read."""
    import hashlib
    from pathlib import Path

    from suspension.design.files import design_text

    try:
        raw = Path(design.source_path).read_bytes()
    except (OSError, TypeError):
        return design_text(design)
    return raw.decode("utf-8") if hashlib.sha256(raw).hexdigest() == design.source_sha256 else design_text(design)


def _add_design(sub) -> None:
    p = sub.add_parser("design", help="solve the T-S fuzzy H-infinity LMIs and write design.json",
                       description="Solve LMIs (26)-(28) for the 16 rules of Table 1, check the result"
                       " independently (certificate) and write the gains, gamma, Lyapunov matrix,"
                       " realization and certificate as JSON. Exit 1 if not certified.")
    _add_common(p)
    p.add_argument("--preset", choices=PRESETS, default=DEFAULT_PRESET,
                   help=f"(default {DEFAULT_PRESET}) balanced: derived from the car and actuator, a comfort"
                   " and a clearance gain by H2 synthesis on ISO 8608 roads (RMS tyre load and travel no worse"
                   " than the passive car's), the blend certified by one Lyapunov matrix; clearance: Table 3's"
                   " comfort rule for corners far from"
                   " their stops, the comfort gain plus a strut spring and damper near them, the blend"
                   " certified by one Lyapunov matrix; paper: Table 3 as printed (gamma from filtered"
                   " road velocity); physical: rattle limit in m, actuator force limit in N, rho from the"
                   " mild road's energy; a --config [design] table overrides its fields ('suspension config"
                   " show' lists them)")
    p.add_argument("--per-rule-lyapunov", action="store_true",
                   help="one Q per rule, as the paper writes (PDC blends are then not certified; default:"
                   " one common Q)")
    p.add_argument("--solver", choices=("CLARABEL", "SCS"), help="SDP solver (default CLARABEL)")
    p.add_argument("--fallback", action="store_true", help="retry with SCS when Clarabel fails"
                   " (SCS is used anyway when Clarabel is not installed); the result is certified either way"
                   " (default: off)")
    p.add_argument("--no-cache", action="store_true",
                   help="solve even when the same design (this vehicle and spec) is in $SUSPENSION_CACHE or"
                   " shipped with the package (default: such a design is checked, re-certified and written,"
                   " not solved; a solved certified design is added to the cache)")
    p.add_argument("--out", required=True, metavar="FILE", help="design JSON to write, required (replaces"
                   " only an earlier design file)")
    p.set_defaults(func=cmd_design)


_INNER_LOOP_OPTIONS = {  # option -> (analysis it belongs to, default)
    "theta_factor": ("tracking", 1.4), "road": ("tracking", "malevolent"), "controller": ("tracking", "fuzzy-hinf"),
    "preset": ("tracking", None), "design": ("tracking", None), "duration": ("tracking", 3.0),
    "masses": ("frequency", "1300,1500"), "law": ("frequency", "arc"), "points": ("frequency", 100),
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
    from suspension.analysis.plots import config_note, plot_bode, plot_tracking, road_title, system_label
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
            sampled = cfg.actuator.command_path != "continuous"  # the loop tracks the command filter's output
            road = preset(args.road)
            plot_tracking(t, cols["force_desired_FR"], {law: cols[f"force_{law}_FR"] for law in runs},
                          tmp / "tracking.png",
                          tracked={law: cols[f"force_filtered_{law}_FR"] for law in runs} if sampled else None,
                          title=f"inner-loop force tracking, θ = {args.theta_factor:g} θ_nominal in the plant;"
                          f" outer loop {system_label(args.controller, ctrl, design_file=args.design)};"
                          f" {road_title(road, args.road)}; {cfg.actuator.command_path} command path"
                          f"{config_note(args.config)}")
        for law, e in out["errors"].items():
            _info(args, f"{law:>12}: RMS error over the four corners {e['rms_error_filtered_n']:.2f} N (the"
                  " figure: FR alone) against the command the inner loop"
                  f" tracks, {e['rms_error_n']:.2f} N against the desired force")
    else:
        if args.design is not None:
            raise ParameterError(f"--design = {args.design!r}: applies to the tracking analysis only")
        from suspension.analysis.innerloop import sweep_frequencies

        masses = _masses(args.masses)
        freqs = sweep_frequencies(args.points)
        # the loop as configured and with the datasheet servo valve the cascade certificate checks
        lags = (cfg.actuator.valve_time_constant_s, cfg.actuator.datasheet_valve_time_constant_s)
        fr = frequency_response(cfg, masses_kg=masses, law=args.law, valve_lags_s=lags, freqs_hz=freqs,
                                on_block=_progress("sine sweep", _quiet(args)))
        with atomic_dir(args.out) as tmp:
            cols = {"freq_hz": fr["freq_hz"]}
            for label, (mag, ph) in fr["curves"].items():
                key = label.replace("m = ", "").replace(" kg", "kg").replace(", ", "_").replace(" ", "_")
                cols[f"magnitude_db_{key}"] = mag
                cols[f"phase_deg_{key}"] = ph
            write_table(tmp / "frequency.csv", cols)
            plot_bode(fr["freq_hz"], fr["curves"], tmp / "bode.png",
                      title=f"inner loop {args.law}: desired → actual force, {len(fr['freq_hz'])} frequencies,"
                      f" {fr['command_path']} command path, car on a flat road (no outer loop)"
                      f"{config_note(args.config)}")
        for label, (mag, ph) in fr["curves"].items():
            _info(args, f"{label}: magnitude {mag.min():+.2f} .. {mag.max():+.2f} dB, phase down to {ph.min():.1f} deg")
    files = ("tracking.csv", "tracking.json", "tracking.png") if args.analysis == "tracking" \
        else ("frequency.csv", "bode.png")
    _info(args, f"wrote {args.out.rstrip('/')}/{files[0]}, {', '.join(files[1:])}")
    return 0


def _masses(text: str) -> list[float]:
    """``--masses``: comma-separated finite sprung masses > 0 kg."""
    from suspension.validation import parse_number

    rule = "must be comma-separated sprung masses in kg, each a finite number > 0, e.g. 1300,1500"
    if text.count(",") >= MAX_MASSES:  # each mass is a sine sweep of minutes: a long list is refused unread
        raise ParameterError(f"--masses: {text.count(',') + 1} masses; at most {MAX_MASSES} (each is a sine sweep)")
    try:
        masses = [parse_number("--masses", m) for m in text.split(",")]
    except ParameterError:
        raise ParameterError(f"--masses = {text!r}: {rule} (each written in decimal)") from None
    if not masses or any(not (math.isfinite(m) and m > 0) for m in masses):
        raise ParameterError(f"--masses = {text!r}: {rule}")
    return masses


MAX_MASSES = 20  # --masses: each is a sine sweep of about half a minute of CPU


def _add_inner_loop(sub) -> None:
    p = sub.add_parser("inner-loop", help="inner-loop analyses: tracking (Fig. 6), frequency (Fig. 7)",
                       description="Two analyses of the hydraulic inner loop; 'suspension inner-loop"
                       " tracking --help' and 'suspension inner-loop frequency --help' give each one's options.")
    analyses = p.add_subparsers(dest="analysis", required=True, parser_class=_Parser, metavar="ANALYSIS")
    texts = {
        "tracking": ("ARC against backstepping force tracking under a wrong theta (Fig. 6)",
                     "ARC against backstepping when the plant's theta is --theta-factor times nominal, with"
                     " --controller as the outer loop on --road; writes tracking.csv (desired and actual FR"
                     " force of each law, N), tracking.json (RMS tracking errors, N, and provenance) and"
                     " tracking.png to --out."),
        "frequency": ("desired -> actual force frequency response for each sprung mass (Fig. 7)",
                      "Desired -> actual actuator force by sine sweep, 0.1-10 Hz, for each of --masses, with"
                      " the valve as configured and with the datasheet servo valve; writes frequency.csv"
                      " (magnitude, dB, and phase, deg, per curve) and bode.png to --out."),
    }
    for analysis, (short, long) in texts.items():
        q = analyses.add_parser(analysis, help=short, description=long)

        def shown(owner: str, text: str, analysis: str = analysis) -> str:
            # the other analysis' options are accepted but hidden, so using one says it does not apply
            return text if owner == analysis else argparse.SUPPRESS

        _add_common(q)
        q.add_argument("--theta-factor", type=_number("--theta-factor"), default=None,
                       help=shown("tracking", "plant theta / theta_nominal, a finite number > 0 (default 1.4)"))
        q.add_argument("--road", default=None, choices=("mild", "malevolent"),
                       help=shown("tracking", "the road: the 0.03 m or the 0.12 m bump (default malevolent)"))
        q.add_argument("--controller", default=None, choices=CONTROLLERS,
                       help=shown("tracking", "the outer loop (default fuzzy-hinf)"))
        q.add_argument("--preset", default=None, choices=PRESETS,
                       help=shown("tracking", "LMI preset of a fuzzy-hinf/hinf outer loop"
                                  f" (default: {DEFAULT_PRESET})"))
        q.add_argument("--design", metavar="FILE",
                       help=shown("tracking", "design.json for a fuzzy-hinf/hinf outer loop (default: the"
                                  " --preset design, cached)"))
        q.add_argument("--duration", type=_number("--duration"), default=None, metavar="S",
                       help=shown("tracking", "simulated time, s (default 3)"))
        q.add_argument("--masses", default=None, metavar="KG,KG",
                       help=shown("frequency", "comma-separated sprung masses, kg, each > 0 (default 1300,1500)"))
        q.add_argument("--law", default=None, choices=("arc", "backstepping"),
                       help=shown("frequency", "the inner law (default arc)"))
        q.add_argument("--points", type=_number("--points", integer=True), default=None, metavar="N",
                       help=shown("frequency", "log-spaced frequencies from 0.1 to 10 Hz, 2 to 1000 (default 100;"
                                  " each is a simulated sine per mass and valve lag)"))
        files = "tracking.csv/.json/.png" if analysis == "tracking" else "frequency.csv and bode.png"
        q.add_argument("--out", required=True, metavar="DIR", help=f"output folder, required (created): {files}")
        q.set_defaults(func=cmd_inner_loop)


def cmd_reproduce(args: argparse.Namespace) -> int:
    from suspension.outputs import check_out_dir
    from suspension.paper.reproduce import reproduce

    check_out_dir(args.out)
    cfg = _config(args.config)
    from suspension.design import DesignCache

    rep = reproduce(cfg, args.out, quick=args.quick, design_path=args.design, cache=DesignCache.from_environment(),
                    progress=lambda m: _info(args, m), argv=args.argv)
    held = sum(c["holds"] for c in rep.claims)
    _info(args, f"{held} of {len(rep.claims)} of the paper's claims hold here, judged with Table 3's design"
                f" (the default design beside it, beyond the paper); see {args.out}/report.md")
    return 0


def _add_reproduce(sub) -> None:
    p = sub.add_parser("reproduce", help="the paper's comparison, figures and report in one run",
                       description="Design the T-S fuzzy H-infinity controller (Table 3's paper preset, cached),"
                       " simulate passive, backstepping + ARC and T-S fuzzy + ARC on the mild and"
                       " malevolent bumps, run the inner-loop studies, judge the paper's claims with Table 3's"
                       " design, show the default design beside it (beyond the paper, not counted), and write"
                       " fig3-fig7.png, metrics.csv/.md, claims.json, report.md, a self-contained report.html and"
                       " assumptions.md (where the paper was silent or wrong, which the report links).")
    _add_common(p)
    p.add_argument("--out", default="results/paper", metavar="DIR", help="output folder (default results/paper)")
    p.add_argument("--design", metavar="FILE", help="show this design.json beyond the paper, beside Table 3's"
                   " (default: the default preset's design, solved once and cached in $SUSPENSION_CACHE); the"
                   " claims are judged with Table 3's design either way")
    p.add_argument("--quick", action="store_true", help="3-point frequency response (for tests; default: off)")
    p.set_defaults(func=cmd_reproduce)


def cmd_sweep(args: argparse.Namespace) -> int:
    from suspension.outputs import check_out_dir
    from suspension.studies.study import load_study
    from suspension.studies.sweep import ChunkFailed, check_dask_address, check_workers, run_study

    # Everything is checked before study.json or chunks/ is written (run_study checks again and
    # reaches the Dask scheduler first).
    check_workers(args.workers, "--workers")  # bounded by this machine's cores
    check_out_dir(args.out)
    if args.dask is not None:
        check_dask_address(args.dask)
    # every scenario validated, with progress: a study of 10^6 scenarios takes minutes to check
    base = _config(args.config) if args.config else None  # the study's base: vehicle ... design tables
    study = load_study(args.study, progress=_progress("checking the study's scenarios",
                                                      _quiet(args) or args.no_progress), base=base)
    _info(args, f"{study.name}: {len(study.scenarios)} scenarios in {study.n_chunks} chunks")
    _compile_note(args, _paths_of({s["controller"] for s in study.scenarios}), n=2)
    try:
        path = run_study(study, args.out, executor="serial" if args.workers == 1 else "process",
                         workers=args.workers, dask=args.dask, progress=not (args.no_progress or _quiet(args)),
                         argv=args.argv, log=lambda m: _info(args, m, err=True), config_file=args.config)
    except ChunkFailed as exc:
        sys.stderr.write(f"suspension: error: {exc}\n")
        return 1
    _info(args, f"wrote {path}, {path.with_suffix('.parquet')}, {path.parent / 'summary.png'}")
    return 0


def _add_sweep(sub) -> None:
    p = sub.add_parser("sweep", help="a grid or Monte Carlo study: one row a scenario, inputs and metrics",
                       description="Run STUDY.toml (see examples/ and suspension.studies.study) in chunks on a local"
                       " process pool (default), serially (--workers 1) or on Dask; write results.csv,"
                       " results.parquet and summary.png to --out. An interrupted run keeps its finished"
                       " chunks: run the same command again to complete it.")
    p.add_argument("study", help="study TOML file")
    p.add_argument("--config", metavar="FILE", help="the study's base: a TOML file with [vehicle], [actuator], [arc],"
                   " [lqr], [backstepping] and [design] tables (as simulate's --config) under the study's own"
                   " values; the controllers are made for its vehicle with the study's fixed values (default: no"
                   " file, the defaults)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder: study.json, chunks/, results.csv,"
                   " results.parquet, summary.png (created; rerunning into it resumes the same study)")
    p.add_argument("--workers", type=_number("--workers", integer=True), default=None,
                   help="processes, 1 to twice the usable cores (default: one per core; 1: serial)")
    p.add_argument("--dask", metavar="ADDRESS", help="a Dask scheduler address, or 'local' for a LocalCluster"
                   " (default: none, a local process pool)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (default: a bar on stderr)")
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
    from suspension.outputs import check_out_dir, design_record, provenance
    from suspension.scenario import parse_controller_choices
    from suspension.studies.compare import compare, write_comparison

    # parse -> scenario -> run -> write: everything is refused before a design is solved or a run starts
    check_out_dir(args.out)
    choices = parse_controller_choices(args.controllers, "--controllers")
    cfg = _config(args.config)
    sc = _scenario(args, cfg, choices[0])  # the one road, inner loop, step and duration of every controller
    road = sc.road
    names = [c.label for c in choices]
    from suspension.design import DesignCache

    bars: dict = {}

    def on_block(name: str, done: int, total: int) -> None:
        bars.setdefault(name, _progress(f"simulate {name}"))(done, total)

    _compile_note(args, _paths_of(c.name for c in choices))
    cmp = compare(cfg, choices, road, sc.inner, duration_s=sc.duration_s, dt_s=sc.dt_s, design_path=args.design,
                  preset=args.preset, cache=DesignCache.from_environment(),
                  on_solve=_solve_note(args, [c.name for c in choices]),
                  on_block=on_block, option_names=_COMPARE_OPTIONS)
    shas = {n: getattr(c, "design_sha256", None) for n, c in cmp.controller_objects.items()}
    used = {n: s for n, s in shas.items() if s is not None}
    prov = provenance(cfg, argv=args.argv, controller=",".join(names), inner=args.inner,
                      design_sha256=next(iter(used.values())) if len(used) == 1 else None, road=road,
                      dt_s=args.dt, duration_s=args.duration,
                      engine=",".join(dict.fromkeys(str(r.meta.get("engine")) for r in cmp.runs.values())),
                      design_sha256_by_controller=used,
                      design_by_controller={n: r for n, c in cmp.controller_objects.items()
                                            if (r := design_record(c)) is not None},
                      controller_choices={c.label: {"controller": c.name, "preset": c.preset,
                                                    "design_file": getattr(cmp.controller_objects[c.label],
                                                                           "design_file", None) or c.design_path}
                                          for c in choices})
    written = write_comparison(cmp, args.out, provenance=prov, rattle_limit_m=cfg.vehicle.rattle_limit_m,
                               road_label=args.road, config_file=args.config)
    _info(args, f"wrote {args.out.rstrip('/')}/{written[0]}, {', '.join(written[1:])}")
    width = max(len(n) for n in names)
    for row in cmp.table:
        ratio = max(row[f"peak_deflection_ratio_{c}"] for c in CORNERS)
        _info(args, f"{row['controller']:>{width}}: RMS FR body accel {row['rms_body_accel_FR']:.3f} m/s^2,"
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
                   help=f"comma-separated outer controllers, each [LABEL=]NAME[@PRESET|@DESIGN.json]: NAME any of"
                   f" {', '.join(CONTROLLERS)}; @PRESET ({', '.join(PRESETS)}) or @FILE (a design.json) gives"
                   " fuzzy-hinf/hinf its design (a file named like a preset: @./paper); LABEL names the row"
                   " (default: the item as written). A controller may be listed more than once with different"
                   " designs, each label once: passive,paper=fuzzy-hinf@paper,fuzzy-hinf")
    p.add_argument("--inner", choices=INNER, default="ideal",
                   help="the one inner loop of every controller: ideal actuator, hydraulic actuator under ARC"
                   " or under backstepping (default: ideal)")
    p.add_argument("--design", metavar="FILE", help="design.json from 'suspension design': used by the listed"
                   " controller written without @ whose rule count it holds (fuzzy-hinf: 16, hinf: 1); without it"
                   " designs come from the cache (computed once)")
    _add_preset(p, PRESET_HELP.replace("fuzzy-hinf/hinf when no --design is given",
                                       "the listed fuzzy-hinf/hinf written without @ or --design"))
    _add_run_options(p)
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created): metrics.csv, metrics.md,"
                   " panels.png, compare.json, and psd.png, psd.csv for a random road")
    p.set_defaults(func=cmd_compare)



def cmd_assess(args: argparse.Namespace) -> int:
    from suspension.outputs import check_out_dir, design_record, provenance
    from suspension.scenario import parse_controller_choices
    from suspension.simulation.metrics import check_sample_rate
    from suspension.studies.assess import assess, write_assessment

    # Everything that can be refused is refused before a design is loaded or a run starts.
    check_out_dir(args.out)
    names = parse_controller_choices(args.controllers, "--controllers")
    check_sample_rate(args.dt, "--dt")
    cfg = _config(args.config)
    bar = _progress("assess: conditions", _quiet(args))
    _compile_note(args, _paths_of(names), n=2)
    a = assess(cfg, names, args.inner, quick=args.quick, dt_s=args.dt, design_path=args.design, preset=args.preset,
               on_solve=_solve_note(args, names), progress=bar, option_names=_COMPARE_OPTIONS)
    used = {n: s for n, c in a.controller_objects.items() if (s := getattr(c, "design_sha256", None)) is not None}
    designs = {n: r for n, c in a.controller_objects.items() if (r := design_record(c)) is not None}
    prov = provenance(cfg, argv=args.argv, controller=",".join(a.controllers), inner=args.inner,
                      design_sha256=next(iter(used.values())) if len(used) == 1 else None, dt_s=args.dt,
                      engine="kernels (the sweep's batched path)", design_sha256_by_controller=used,
                      design_by_controller=designs, config_file=args.config, design_file=args.design)
    car = f"config {args.config}" if args.config else "the default car (the paper's Table 2)"
    flown = "; ".join(f"{n}: design preset {r['preset']}, sha256 {str(r['sha256'])[:12]}" for n, r in designs.items())
    written = write_assessment(a, args.out, provenance=prov, heading=f"Vehicle: {car}." + (f" {flown}." if flown
                                                                                             else ""),
                               config_file=args.config)
    _info(args, f"wrote {args.out.rstrip('/')}/{written[0]}, {', '.join(written[1:])}")
    for v in a.verdicts:
        _info(args, f"{v.controller}: {v.summary}")
    return 0


_ASSESS_INNER = "arc"  # suspension.studies.assess.DEFAULT_INNER (not imported: --help stays fast)


def _add_assess(sub) -> None:
    p = sub.add_parser("assess", help="rate controllers on a standard battery of roads against passive; say which"
                       " targets hold",
                       description="Run the listed controllers and the passive car (always run, so every ratio"
                       " exists) on a standard battery through one inner loop, on the sweep's batched path:"
                       " ISO 8608 classes A-E at 10, 20, 30 m/s (seeds 0-2, each run max(10 s, 1000 m / speed)),"
                       " 1-cos bumps of 1-15 cm at 5-30 m/s, potholes of 3 and 5 cm and kerb steps of 4 and 8"
                       " cm at 5 and 15 m/s (4 s each). Writes to --out: scorecard.csv (one row per condition"
                       " and controller: condition columns, controller, every metric and its ratio to passive),"
                       " scorecard.md (the targets held or failed with the worst condition, and the ratios),"
                       " scorecard.png (ratios to passive per condition, targets drawn in) and assess.json"
                       " (provenance, battery, verdicts). Targets (against passive): T1 ISO A-D Wk RMS <= 0.8x;"
                       " T2 there RMS dynamic tyre load <= 1.0x; T3 there no contact where passive has none;"
                       " T4 ISO D-E no more contacts and Wk RMS <= 1.0x; T5 bumps 1-3 cm RMS body accel <= 0.3x;"
                       " T6 every bump, pothole, kerb RMS and peak body accel <= 1.0x; T7 there no wheel off the"
                       " ground longer than passive's; T8 there no contact up to 12 cm at <= 20 m/s.")
    _add_common(p)
    p.add_argument("--controllers", required=True, metavar="LIST",
                   help=f"comma-separated outer controllers, each [LABEL=]NAME[@PRESET|@DESIGN.json] as in compare:"
                   f" NAME any of {', '.join(CONTROLLERS)}, a design controller listed more than once under labels"
                   " of its own (passive is run in any case)")
    p.add_argument("--inner", choices=INNER, default=_ASSESS_INNER,
                   help=f"the one inner loop of every run (default: {_ASSESS_INNER}, as the targets are stated)")
    p.add_argument("--design", metavar="FILE", help="design.json from 'suspension design': used by the listed"
                   " controller whose rule count it holds (fuzzy-hinf: 16, hinf: 1); without it designs come"
                   " from the cache (computed once)")
    _add_preset(p, PRESET_HELP.replace("fuzzy-hinf/hinf when no --design is given",
                                       "the listed fuzzy-hinf/hinf without --design"))
    p.add_argument("--quick", action="store_true", help="six short conditions (ISO B, D at 20 m/s, 3 s; a 2 and a 9"
                   " cm bump; a 5 cm pothole; an 8 cm kerb) for tests and a first look, not the full battery"
                   " (default: off, the full battery of 85 conditions)")
    p.add_argument("--dt", type=_number("--dt"), default=1e-3, metavar="S", help="RK4 step, s (default 0.001;"
                   " at most 0.004 for the ISO 2631-1 weighting)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created): scorecard.csv,"
                   " scorecard.md, scorecard.png, assess.json")
    p.set_defaults(func=cmd_assess)


#: The controllers whose linear closed loop ``frequency`` draws (state feedback; backstepping is not linear).
_FREQUENCY_CONTROLLERS = ("passive", "lqr", "hinf", "fuzzy-hinf")


def _frequency_of(name: str, controller, cfg, opts: dict):
    """The linear closed loop's response of one controller (passive: the car alone; a fuzzy design rule by rule)."""
    from suspension.analysis.frequency import frequency_response

    if name == "passive" or getattr(controller, "gains", None) is None:
        return frequency_response(cfg.vehicle, **opts)
    gains = controller.gains
    many = gains.shape[0] > 1
    return frequency_response(cfg.vehicle, gains, names=None if many else (name,),
                              rules=controller.rules if many else None, **opts)


def _frequency_controllers(args: argparse.Namespace, cfg) -> dict:
    """``--controllers``: each listed state-feedback controller once, a design file to the one whose
    rule count it holds (as ``compare``); checked before any design is solved."""
    from suspension.studies.compare import build_controllers, parse_controllers

    if any(c in str(args.controllers) for c in "=@"):  # compare's LABEL=NAME@DESIGN items draw one design each
        raise ParameterError(f"--controllers = {args.controllers!r}: frequency takes controller names only (no"
                             " LABEL= or @PRESET/@FILE: that is compare's and assess' form); one design per run,"
                             " chosen with --preset or --design")
    names = parse_controllers(args.controllers, "--controllers")
    for name in names:
        if name not in _FREQUENCY_CONTROLLERS:
            raise ParameterError(f"--controllers = {args.controllers!r}: {name} has no linear closed loop to draw;"
                                 f" allowed: {', '.join(_FREQUENCY_CONTROLLERS)}")
    from suspension.design import DesignCache

    return build_controllers(cfg, names, design_path=args.design, preset=args.preset,
                             cache=DesignCache.from_environment(), on_solve=_solve_note(args, names),
                             option_names=_COMPARE_OPTIONS)


def cmd_frequency(args: argparse.Namespace) -> int:
    from suspension.analysis.frequency import OUTPUTS, UNITS, check_frequency_options, long_table
    from suspension.analysis.plots import config_note, plot_frequency, system_label
    from suspension.model.plant import modes
    from suspension.outputs import atomic_dir, check_out_dir, provenance, to_json, write_table

    check_out_dir(args.out)
    fmin, fmax, points = check_frequency_options(args.fmin_hz, args.fmax_hz, args.points, args.input)
    if args.controllers is not None and args.controller is not None:
        raise ParameterError(f"--controller = {args.controller!r} with --controllers = {args.controllers!r}: give one"
                             " or the other (--controllers draws several in one figure)")
    cfg = _config(args.config)
    if args.controllers is None:
        args.controller = args.controller or "passive"
        objects = {args.controller: _controller(args, cfg)}  # refuses --design/--preset where they do not apply
    else:
        objects = _frequency_controllers(args, cfg)
    names = list(objects)
    opts = {"input_corner": args.input, "fmin_hz": fmin, "fmax_hz": fmax, "points": points}
    passive = _frequency_of("passive", None, cfg, opts)
    responses = {n: passive if n == "passive" else _frequency_of(n, c, cfg, opts) for n, c in objects.items()}
    file_sha = None
    if args.design is not None:
        import hashlib
        from pathlib import Path

        file_sha = hashlib.sha256(Path(args.design).read_bytes()).hexdigest()
    labels = {n: system_label(n, c, design_file=args.design if getattr(c, "design_sha256", None) == file_sha
                              and file_sha is not None else None) for n, c in objects.items()}
    mode_rows = modes(cfg.vehicle)
    loops = []
    for name, fr in responses.items():
        for j, loop in enumerate(fr.loops):
            entry = {"name": loop, "peaks": fr.peaks(j),
                     "least_damping_ratio": float(min(-p.real / abs(p) for p in fr.poles[j]))}
            if args.controllers is not None:
                entry = {"controller": name, **entry}
            if fr.rules is not None:
                entry["rule"], entry["lambda"] = j + 1, fr.rules[j].astype(int).tolist()
            loops.append(entry)
    single = objects[names[0]] if len(names) == 1 else None
    shas = {n: s for n, c in objects.items() if (s := getattr(c, "design_sha256", None)) is not None}
    prov = provenance(cfg, argv=args.argv, controller=",".join(names), inner="ideal (linear, no saturation)",
                      controller_obj=single, design_path=args.design if single is not None else None,
                      design_sha256=None if single is not None or len(shas) != 1 else next(iter(shas.values())),
                      input_corner=args.input, fmin_hz=fmin, fmax_hz=fmax, points=points,
                      **({"design_sha256_by_controller": shas, "legend": labels} if args.controllers is not None
                         else {}))
    summary = to_json({**prov, "units": {name: UNITS[name.rsplit("_", 1)[0]] for name in OUTPUTS},
                       "loops": loops, "passive_peaks": passive.peaks(), "modes": mode_rows},
                      what="frequency.json")
    shown = ", ".join(labels.values())
    with atomic_dir(args.out) as tmp:
        # --controller: one controller's columns as ever; --controllers: the long format, controller first
        write_table(tmp / "frequency.csv", responses[names[0]].table() if args.controllers is None
                    else long_table(responses))
        (tmp / "frequency.json").write_text(summary, encoding="utf-8")
        plot_frequency(responses, tmp / "frequency.png", reference=None if "passive" in responses else passive,
                       modes=mode_rows, output=args.output, labels=labels,
                       title=f"{shown}: linear closed loop, ideal actuator (inner loop: none, no saturation)"
                       f"{config_note(args.config)}")
    _info(args, f"wrote {args.out.rstrip('/')}/frequency.csv, frequency.json, frequency.png")
    key = f"body_accel_{args.input}"
    shown_peaks = {"passive": passive} if "passive" not in responses else {}
    for name, fr in {**shown_peaks, **responses}.items():
        peaks = [fr.peaks(j)[key] for j in range(len(fr.loops))]
        if len(peaks) == 1:
            _info(args, f"{name}: peak {key} {peaks[0]['peak']:.4g} (m/s^2)/m at {peaks[0]['at_hz']:.3g} Hz")
            continue
        lo, hi = (min(range(len(peaks)), key=lambda j: s * peaks[j]["peak"]) for s in (1, -1))
        _info(args, f"{name}, {len(peaks)} rules: peak {key} (m/s^2)/m from {peaks[lo]['peak']:.4g} (rule"
              f" {lo + 1}) to {peaks[hi]['peak']:.4g} (rule {hi + 1}); every rule's peaks are in frequency.json")
    return 0


#: ``frequency --output``: the twelve outputs' names (analysis.frequency.OUTPUTS, not imported: --help stays fast).
_FREQUENCY_OUTPUTS = tuple(f"{s}_{c}" for s in ("body_accel", "deflection", "tyre_deflection") for c in CORNERS)


def _add_frequency(sub) -> None:
    p = sub.add_parser("frequency", help="frequency response of the linear closed loop to the road at one corner",
                       description="The linear closed loop of --controller with an ideal actuator (no"
                       " saturation), driven by road displacement at the --input corner only: writes"
                       " frequency.csv (frequency_hz, then body_accel_<C> in (m/s^2)/m, deflection_<C> and"
                       " tyre_deflection_<C> in m/m for C in FR FL RR RL, each magnitude under its name and"
                       " its phase as <name>_phase_deg; a fuzzy design: one block of rows per rule, column"
                       " rule first), frequency.json (provenance, peaks, modes) and frequency.png (magnitude"
                       " in dB, one colour per controller, passive dashed, body and wheel-hop modes marked; a fuzzy"
                       " design's 16 rules in its colour, the comfort rule wide, the all-clearance rule dashed)."
                       " --controllers a,b,c overlays several in one figure and writes frequency.csv in long"
                       " format: a controller column first, then rule (empty but for a fuzzy design), then the"
                       " columns above, one block of rows per controller.")
    _add_common(p)
    p.add_argument("--controller", choices=_FREQUENCY_CONTROLLERS, default=None,
                   help="state-feedback outer controller (default: passive); fuzzy-hinf is drawn rule by rule")
    p.add_argument("--controllers", default=None, metavar="LIST",
                   help=f"comma-separated controllers, each once, any of {', '.join(_FREQUENCY_CONTROLLERS)}: all in"
                   " one figure, one colour each, frequency.csv in long format (instead of --controller; --design"
                   " goes to the listed controller whose rule count it holds, --preset to the others)")
    p.add_argument("--output", choices=_FREQUENCY_OUTPUTS, default=None, metavar="NAME",
                   help="draw this output alone, magnitude and phase (e.g. body_accel_FR, deflection_RL,"
                   " tyre_deflection_FR; default: all twelve); frequency.csv has every output either way")
    p.add_argument("--input", choices=CORNERS, default="FR",
                   help="the corner whose road moves; the other three are held at zero (default: FR)")
    p.add_argument("--fmin-hz", type=_number("--fmin-hz"), default=0.1, metavar="HZ",
                   help="lowest frequency, Hz (default 0.1)")
    p.add_argument("--fmax-hz", type=_number("--fmax-hz"), default=30.0, metavar="HZ",
                   help="highest frequency, Hz (default 30)")
    p.add_argument("--points", type=_number("--points", integer=True), default=400, metavar="N",
                   help="log-spaced frequencies, 2 to 100000 (default 400)")
    p.add_argument("--design", metavar="FILE", help="design.json from 'suspension design' (fuzzy-hinf: 16 rules,"
                   " hinf: 1), checked and re-certified on load; without it the preset's design is computed"
                   " once and cached")
    _add_preset(p)
    p.add_argument("--out", required=True, metavar="DIR",
                   help="output folder (created): frequency.csv, frequency.json, frequency.png")
    p.set_defaults(func=cmd_frequency)


_EXTRA_COMMANDS: list = [_add_design, _add_inner_loop, _add_reproduce, _add_sweep, _add_compare, _add_assess,
                         _add_frequency, _add_config]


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
        output written; also an output folder held by another run), 1 a run with no true result
        (it diverged) or an output that could not be written (a full disk: one line naming the
        file, nothing written), 130 interrupted (Ctrl-C), 143 terminated (SIGTERM), 129 hung up.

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
    got = _SIGNALS  # the signal that stopped the run, if one did
    got.clear()
    held: dict = {}
    old = _catch_termination(got, held)
    try:
        with _claim(args) as claim:  # the output is this run's from before any work to the end
            args.claim = held["claim"] = claim
            code = args.func(args)
            _check_signals()  # a signal whose exception was swallowed (raised inside a library's callback)
            if code == 0 and claim is not None and claim.note():
                _info(args, claim.note(), err=bool(getattr(args, "json", False)))
            return code
    except (ParameterError, MissingDependencyError) as exc:
        sys.stderr.write(f"suspension: error: {_one_line(exc)}\n")
        return 2
    except (SimulationError, OutputError) as exc:  # no true result, or it could not be written
        sys.stderr.write(f"suspension: error: {_one_line(exc)}\n")
        return 1
    except KeyboardInterrupt as exc:  # a sweep says what it kept; everything else writes atomically
        name = {signal.SIGTERM: "terminated (SIGTERM)", signal.SIGHUP: "hung up (SIGHUP)"}.get(got[0]) \
            if got else "interrupted"
        text = _one_line(exc) if not isinstance(exc, _Terminated) else ""
        if text and got:
            text = text.replace("interrupted", name, 1)
        sys.stderr.write(f"suspension: {text or name + '; nothing was written'}\n")
        return 128 + got[0] if got else 130
    except OSError as exc:  # any other OS error (reading the design cache, a full disk): one line
        what = f"{exc.filename}: " if exc.filename else ""
        sys.stderr.write(f"suspension: error: {what}{exc.strerror or _one_line(exc) or type(exc).__name__}\n")
        return 1
    finally:
        for signum, handler in old.items():
            if signum == "unraisablehook":
                sys.unraisablehook = handler
            else:
                signal.signal(signum, handler)
        got.clear()


class _Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised where the program is, as Ctrl-C would be: the same clean-up runs."""


#: The termination signals this process received (the CLI is the application; signals are the
#: process's): an exception raised in a signal handler can be swallowed by a library's callback
#: (numba's compiler calls back through ctypes), so progress callbacks, a sweep's chunks and every
#: commit of outputs look here too, and a signalled run never writes its outputs.
_SIGNALS: list[int] = []


def _check_signals() -> None:
    if _SIGNALS:
        raise _Terminated()


def _catch_termination(got: list[int], held: dict) -> dict:
    """Handle SIGTERM and SIGHUP as SIGINT (a clean stop); the old handlers, to restore."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        return {}

    def stop(signum, frame):
        got.append(signum)
        if held.get("claim") is not None:
            held["claim"].stopped = signum  # its commit refuses, even if this exception is swallowed
        raise _Terminated()

    old = {}
    for signum in (signal.SIGTERM, getattr(signal, "SIGHUP", None)):
        if signum is not None:
            old[signum] = signal.signal(signum, stop)
    # A signal landing inside a callback Python cannot raise from (an import's module-lock
    # weakref, a ctypes callback) is "unraisable": the run still stops through ``got`` (checked
    # at every progress step and commit), so that one exception is not printed as a traceback.
    default_hook = sys.unraisablehook

    def hook(unraisable):
        if not isinstance(unraisable.exc_value, _Terminated):
            default_hook(unraisable)

    old["unraisablehook"] = default_hook
    sys.unraisablehook = hook
    return old


#: What each command writes into its --out folder (checked before any work: no folder in their place).
def _out_files(args: argparse.Namespace) -> list[str]:
    cmd = args.command
    if cmd == "simulate":
        return [f"timeseries.{args.format}", "metrics.json", "panels.png"] + (
            [f"animation.{args.animate}"] if args.animate is not None else [])
    if cmd == "compare":
        psd = ["psd.png", "psd.csv"] if str(args.road).strip().startswith("iso8608") else []
        return ["metrics.csv", "metrics.md", "panels.png", "compare.json", *psd]
    if cmd == "assess":
        return ["scorecard.csv", "scorecard.md", "scorecard.png", "assess.json"]
    if cmd == "frequency":
        return ["frequency.csv", "frequency.json", "frequency.png"]
    if cmd == "inner-loop":
        return ["tracking.csv", "tracking.json", "tracking.png"] if args.analysis == "tracking" \
            else ["frequency.csv", "bode.png"]
    if cmd == "sweep":
        return ["results.csv", "results.parquet", "summary.png", "study.json", "chunks"]
    return []


DESIGN_RESERVE_BYTES = 512 << 10  # a design file is 0.05-0.2 MB: room for it is taken before the solve


@contextmanager
def _claim(args: argparse.Namespace):
    """Hold the command's --out (a folder, or design's file) for the whole run; None for a
    command that writes nothing."""
    from suspension.outputs import claim_output

    out = getattr(args, "out", None)
    if out is None:
        yield None
        return
    command = shlex.join(["suspension", *args.argv])
    if args.command == "design":
        from suspension.design.files import is_design_file

        with claim_output(out, kind="file", command=command, replaces=is_design_file,
                          replaces_what="suspension-design", reserve_bytes=DESIGN_RESERVE_BYTES) as claim:
            yield claim
        return
    with claim_output(out, command=command, files=_out_files(args), sweep=args.command == "sweep") as claim:
        yield claim


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())  # a message with a newline in it is still one line


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
