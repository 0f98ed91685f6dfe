"""The presets' designs for the default car (Table 2's, ``Config()``), shipped as package data.

A design is data. Solving the designs a first run needs took minutes of a first ``reproduce``
(five designs, one of them 16 solves); the package ships them in ``suspension/data/designs/``, as
the design files :class:`~suspension.design.DesignCache` writes and named as it names them (by
:func:`~suspension.design.spec_hash` of vehicle and spec). A cache that has no file of its own for
a (vehicle, spec) looks there before it solves, and loads the file like any design file: checked
against the vehicle and re-certified (:func:`~suspension.design.load_design`, about 0.3 s). Only an
exact match is used: another car, another spec or a ``[design]`` override is solved as before.

Shipped, for ``Config()``: ``fuzzy-hinf`` (16 rules) and ``hinf`` (its single rule) of every preset
(:data:`~suspension.design.PRESETS`), and the paper preset with one Lyapunov matrix per rule (the
paper's own form, which the reproduction's trade-off runs; it is not certified, so it is loaded only
where an uncertified design is asked for).

When the default car, a preset or the design code changes, the shipped files no longer match (a
fast test says which are missing); regenerate them, solving each afresh, with::

    .venv/bin/python scripts/ship_designs.py --write

(``--check`` lists what is missing or stale without solving, exit 1 if anything is).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from suspension.design.presets import PRESETS
from suspension.design.record import spec_hash
from suspension.design.spec import HinfSpec, preset_spec, single_rule_spec
from suspension.model.params import Config, VehicleParams

__all__ = ["SHIPPED_DIR", "shipped_specs", "shipped_path", "shipped_name", "missing_and_stale", "write_shipped"]

#: The directory of the shipped design files (package data).
SHIPPED_DIR = Path(__file__).resolve().parents[1] / "data" / "designs"


def shipped_name(vehicle: VehicleParams, spec: HinfSpec) -> str:
    """The file name of the design for (``vehicle``, ``spec``): the one a DesignCache gives it.

    Parameters
    ----------
    vehicle : VehicleParams
    spec : HinfSpec

    Returns
    -------
    str

    Examples
    --------
    >>> from suspension.design import preset_spec
    >>> shipped_name(VehicleParams(), preset_spec("paper")).startswith("design-paper-")
    True
    """
    return f"design-{spec.name}-{spec_hash(vehicle, spec)}.json"


def shipped_specs(cfg: Config | None = None) -> list[HinfSpec]:
    """The specs whose designs are shipped, for ``cfg`` (default ``Config()``, the only config they
    are shipped for): the 16-rule spec and its single rule of every preset, as the registry makes
    them (``registry.design_spec``), and the paper preset with one Lyapunov matrix per rule.

    Parameters
    ----------
    cfg : Config, optional

    Returns
    -------
    list of HinfSpec

    Examples
    --------
    >>> [s.name for s in shipped_specs()][:3]
    ['balanced', 'balanced-single', 'clearance']
    """
    cfg = cfg or Config()
    out = []
    for name in PRESETS:
        spec = preset_spec(name, cfg.vehicle, cfg.actuator.force_limit_n, actuator=cfg.actuator, arc=cfg.arc)
        out += [spec, single_rule_spec(spec)]
        if name == "paper":  # the paper's per-rule form (paper.tradeoff runs it, uncertified)
            out.append(replace(spec, common_lyapunov=False))
    return out


def shipped_path(vehicle: VehicleParams, spec: HinfSpec, directory: str | Path | None = None) -> Path | None:
    """The shipped design file for (``vehicle``, ``spec``), or None when none is shipped.

    Parameters
    ----------
    vehicle : VehicleParams
    spec : HinfSpec
    directory : str or Path, optional
        Default :data:`SHIPPED_DIR`.

    Returns
    -------
    Path or None

    Examples
    --------
    >>> from suspension.design import preset_spec
    >>> shipped_path(VehicleParams(), preset_spec("paper")) is not None
    True
    >>> shipped_path(VehicleParams(sprung_mass_kg=1500.0), preset_spec("paper")) is None
    True
    """
    path = Path(directory or SHIPPED_DIR) / shipped_name(vehicle, spec)
    return path if path.is_file() else None


def missing_and_stale(directory: str | Path | None = None, cfg: Config | None = None) -> tuple[list[str], list[str]]:
    """The shipped specs without a file (names), and the files no shipped spec names.

    Parameters
    ----------
    directory : str or Path, optional
        Default :data:`SHIPPED_DIR`.
    cfg : Config, optional
        Default ``Config()``.

    Returns
    -------
    missing, stale : list of str

    Examples
    --------
    >>> missing_and_stale()
    ([], [])
    """
    directory = Path(directory or SHIPPED_DIR)
    cfg = cfg or Config()
    want = {shipped_name(cfg.vehicle, s): s for s in shipped_specs(cfg)}
    have = {p.name for p in directory.glob("design-*.json")} if directory.is_dir() else set()
    return sorted(n for n in want if n not in have), sorted(have - set(want))


def write_shipped(directory: str | Path | None = None, cfg: Config | None = None,
                  progress=None, missing_only: bool = False) -> list[Path]:
    """Solve every shipped spec afresh (or, ``missing_only``, each without a file) and write its
    design file to ``directory`` (default :data:`SHIPPED_DIR`); files no shipped spec names are removed.

    Parameters
    ----------
    directory : str or Path, optional
    cfg : Config, optional
        Default ``Config()``.
    progress : callable, optional
        Called with a line of text before each solve.
    missing_only : bool
        Solve only the specs that have no file (after a new preset; the others are kept).

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    NotCertifiedError
        A design that must be certified (all but the per-rule paper form) is not; nothing more is written.

    Examples
    --------
    >>> import tempfile
    >>> paths = write_shipped(tempfile.mkdtemp())  # doctest: +SKIP
    """
    from suspension.design import solve
    from suspension.design.certificate import failed_checks
    from suspension.design.files import save_design
    from suspension.exceptions import NotCertifiedError

    directory = Path(directory or SHIPPED_DIR)
    cfg = cfg or Config()
    written = []
    missing = set(missing_and_stale(directory, cfg)[0])
    for spec in shipped_specs(cfg):
        if missing_only and shipped_name(cfg.vehicle, spec) not in missing:
            continue
        if progress is not None:
            progress(f"solving {spec.name} ({len(spec.rules)} rules, "
                     f"{'one Lyapunov matrix' if spec.common_lyapunov else 'one Lyapunov matrix per rule'})")
        design = solve.synthesize(cfg.vehicle, spec)
        if not design.certified and spec.common_lyapunov:
            raise NotCertifiedError(f"the {spec.name} design is not certified (failed:"
                                    f" {failed_checks(design.certificate)}); it is not shipped")
        path = directory / shipped_name(cfg.vehicle, spec)
        save_design(design, path)
        written.append(path)
    for name in missing_and_stale(directory, cfg)[1]:
        (directory / name).unlink()
    return written
