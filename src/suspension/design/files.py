"""Design files: strict JSON written by :func:`save_design`, checked field by field and
re-certified by :func:`load_design`."""

from __future__ import annotations

import copy
import hashlib
import json
import re
import threading
from collections import OrderedDict
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from suspension.design.certificate import CERTIFICATE_RTOL, certificate_mismatch, certify, failed_checks
from suspension.design.lmis import scale
from suspension.design.record import Design
from suspension.design.spec import HinfSpec, check_rules
from suspension.exceptions import DesignFileError, NotCertifiedError, ParameterError, ParameterTypeError
from suspension.inputs import read_input
from suspension.model.params import CORNERS, VehicleParams
from suspension.model.plant import FullCar, Realization
from suspension.validation import check_number, check_path, check_type, parse_number, short_repr

__all__ = ["save_design", "load_design", "check_design_vehicle", "DESIGN_FORMAT", "MATCH_RTOL",
           "SIMULATION_ONLY_FIELDS", "design_text", "is_design_file"]

# --------------------------------------------------------------------------------- files
DESIGN_FORMAT = "suspension-design/1"
#: A file's matrix entry may differ from the vehicle's by this fraction of that matrix's largest entry
#: (JSON round-trips floats exactly; this leaves room only for BLAS rounding on another machine).
MATCH_RTOL = 1e-9
#: Vehicle fields the design does not depend on: they switch or shape the simulation's nonlinear
#: effects only. Every other field of the vehicle a file records must equal the run's.
SIMULATION_ONLY_FIELDS = ("bump_stops", "tyre_liftoff", "bumpstop_stiffness_npm", "bumpstop_damping_nspm",
                          "gravity_mps2")
_MATRICES = ("A", "B_u", "B_w", "C_accel", "D_accel", "C_deflection")
_DESIGN_KEYS = ("states", "disturbance", "corners", *_MATRICES, "rules", "gains", "gamma", "gamma_squared",
                "gamma_joint", "rule_gammas", "lyapunov", "common_lyapunov", "rho", "solver", "status",
                "solve_time_s", "scaling", "certificate", "iterations", "preset", "vehicle", "format")
_OPTIONAL_KEYS = ("synthesis",)  # files written before the structured H2 synthesis have none


class _CertificateMemo:
    """The certificates :func:`load_design` recomputed in this process, by the SHA-256 of the file's
    bytes (the design is rebuilt from those bytes alone, so its certificate is a function of them): a
    command that loads one file several times certifies it once. Nothing is kept across processes:
    every command certifies every file it reads. Bounded, thread-safe; copies in and out."""

    def __init__(self, size: int = 64) -> None:
        self._size = size
        self._certs: OrderedDict[str, dict[str, Any]] = OrderedDict()
        self._lock = threading.Lock()

    def certificate(self, digest: str, design: Design) -> dict[str, Any]:
        with self._lock:
            if digest in self._certs:
                self._certs.move_to_end(digest)
                return copy.deepcopy(self._certs[digest])
        cert = certify(design)
        with self._lock:
            self._certs[digest] = copy.deepcopy(cert)
            while len(self._certs) > self._size:
                self._certs.popitem(last=False)
        return cert


_CERTIFIED = _CertificateMemo()


def _finite_or_none(obj: Any) -> Any:
    """``obj`` with every non-finite float replaced by None (strict JSON has no NaN or Infinity)."""
    if isinstance(obj, float):
        return obj if np.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite_or_none(v) for v in obj]
    return obj


def save_design(design: Design, path: str | Path) -> None:
    """Write ``design`` to ``path`` as a design file, atomically and as strict JSON.

    A non-finite figure (the H-infinity norm of an unstable loop in a failed certificate) is
    written as null, and such a file is refused on load. The vehicle written is ``design.vehicle``.

    Parameters
    ----------
    design : Design
        What :func:`~suspension.design.synthesize` or :func:`load_design` returned.
    path : str or Path
        The file; its directory is created.

    Examples
    --------
    >>> from suspension.design import DesignCache, preset_spec
    >>> from suspension.model.params import VehicleParams
    >>> design = DesignCache.from_environment().get_or_solve(VehicleParams(), preset_spec("paper"))  # once: ~20 s
    >>> import json, tempfile, pathlib
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "paper.json"
    >>> save_design(design, path)
    >>> json.loads(path.read_text())["format"]
    'suspension-design/1'

    Returns
    -------
    None
    """
    from suspension.outputs import atomic_write_text

    if not callable(getattr(design, "to_json", None)):  # a Design (or a stand-in with its to_json)
        check_type("design", design, Design, "a suspension.design.Design (synthesize, load_design)")
    check_path("path", path)
    atomic_write_text(path, design_text(design))


def design_text(design: Design) -> str:
    """The text of ``design``'s file, as :func:`save_design` writes it (strict JSON).

    Parameters
    ----------
    design : Design

    Returns
    -------
    str

    Examples
    --------
    >>> from suspension.design import DesignCache, preset_spec
    >>> from suspension.model.params import VehicleParams
    >>> design = DesignCache.from_environment().get_or_solve(VehicleParams(), preset_spec("paper"))  # once: ~20 s
    >>> json.loads(design_text(design))["preset"]["name"]
    'paper'
    """
    return json.dumps(_finite_or_none(design.to_json()), indent=1, allow_nan=False) + "\n"


def is_design_file(path: str | Path) -> bool:
    """Whether ``path`` parses as a design file: a regular file of strict JSON holding an object
    with a ``suspension-design/N`` format and exactly a design file's keys (what ``design --out``
    may replace; its numbers are not checked here).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    bool

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "notes.txt"
    >>> _ = p.write_text('my notes: "format": "suspension-design/1"')
    >>> is_design_file(p)
    False
    """
    try:
        data = json.loads(read_input(path, "design").decode("utf-8"), parse_constant=_no_constant)
    except (ParameterError, UnicodeDecodeError, ValueError):
        return False
    return (isinstance(data, dict) and isinstance(data.get("format"), str)
            and re.fullmatch(r"suspension-design/\d+", data["format"]) is not None and set(data) == set(_DESIGN_KEYS))


class _File:
    """Field checks of one design file; every refusal names the file, the key and the value."""

    def __init__(self, where: str) -> None:
        self.where = where

    def error(self, text: str) -> DesignFileError:
        return DesignFileError(f"design file {self.where!r}: {text}")

    def bad(self, key: str, value: Any, must: str) -> DesignFileError:
        return self.error(f"{key} = {short_repr(value)}: must be {must}")

    def number(self, value: Any, key: str, *, optional: bool = False, lo: float = 0.0,
               strict: bool = True) -> float | None:
        try:
            return check_number(key, value, lo=lo, strict=strict, whole=True, optional=optional)
        except ParameterError as exc:  # the same words, as this file's error
            raise self.error(str(exc)) from None

    def strings(self, value: Any, key: str, length: int | tuple[int, ...]) -> list[str]:
        lengths = (length,) if isinstance(length, int) else length
        if (not isinstance(value, list) or len(value) not in lengths
                or not all(isinstance(x, str) and x for x in value) or len(set(value)) != len(value)):
            raise self.bad(key, value, f"a list of {' or '.join(map(str, lengths))} distinct names")
        return value

    def array(self, value: Any, key: str, shape: tuple[int, ...], what: str) -> np.ndarray:
        """A nested list of finite numbers of exactly ``shape`` (``what`` names the axes)."""
        must = f"a {' x '.join(map(str, shape))} array ({what}) of finite numbers"
        if not isinstance(value, list):
            raise self.bad(key, value, must)
        try:
            a = np.array(value, dtype=object)
        except ValueError:
            a = None
        if a is None or any(isinstance(x, list) for x in a.flat):  # rows of different lengths
            raise self.error(f"{key} = a ragged list: must be {must}")
        if a.shape != shape:  # the shape, not a screenful of numbers
            raise self.error(f"{key} = a {' x '.join(map(str, a.shape))} list: must be {must}")
        for idx in np.ndindex(shape):
            x = a[idx]
            try:
                check_number(f"{key}{list(idx)}", x, whole=True)
            except ParameterError as exc:
                raise self.error(str(exc)) from None
        return a.astype(float)


def _no_constant(name: str) -> None:
    raise ValueError(f"{name} is not a JSON number")


def _json_int(text: str) -> int:
    """A JSON integer, at most MAX_INT_DIGITS digits (a 5000-digit one would hit Python's limit)."""
    return parse_number("an integer", text, integer=True)  # refusals end in 'not valid JSON (...)'



def _read_design(data: dict[str, Any], where: str) -> tuple[Design, VehicleParams]:
    """Rebuild the :class:`Design` a file holds, checking every field's type and shape first.

    The stored certificate is read (its verdict is compared later) but not trusted; the returned
    design has an empty certificate.
    """
    f = _File(where)
    missing = [k for k in _DESIGN_KEYS if k not in data]
    if missing:
        raise f.error(f"missing key {missing[0]!r}")
    unknown = sorted(set(data) - set(_DESIGN_KEYS) - set(_OPTIONAL_KEYS))
    if unknown:
        raise f.error(f"{unknown[0]!r}: unknown key; a design file has the keys {', '.join(_DESIGN_KEYS)}"
                      f" and may have {', '.join(_OPTIONAL_KEYS)}")
    if data["format"] != DESIGN_FORMAT:
        raise f.bad("format", data["format"], repr(DESIGN_FORMAT))
    states = f.strings(data["states"], "states", (14, 18))
    n = len(states)
    disturbance = f.strings(data["disturbance"], "disturbance", 4)
    if data["corners"] != list(CORNERS):
        raise f.bad("corners", data["corners"], f"{list(CORNERS)}")
    shapes = {"A": ((n, n), "states x states"), "B_u": ((n, 4), "states x forces"),
              "B_w": ((n, 4), "states x disturbances"), "C_accel": ((4, n), "corners x states"),
              "D_accel": ((4, 4), "corners x forces"), "C_deflection": ((4, n), "corners x states")}
    mats = {k: f.array(data[k], k, *shapes[k]) for k in _MATRICES}
    try:
        spec = HinfSpec.from_dict(data["preset"], "preset")
        check_rules(data["rules"], "rules")
        # as recorded, research values too: check_design_vehicle compares it with the run's own vehicle,
        # which passed its plausible ranges (or was made for research) when it was made
        vehicle = VehicleParams.from_dict(data["vehicle"], allow_implausible=True)
    except ParameterError as exc:  # the spec's, the rules' and the vehicle's own checks, named
        raise f.error(str(exc)) from None
    rules = [tuple(int(v) for v in r) for r in data["rules"]]
    if rules != [tuple(r) for r in spec.rules]:
        raise f.bad("rules", data["rules"], f"the rules of preset.rules ({short_repr([list(r) for r in spec.rules])})")
    R = len(rules)
    gains = f.array(data["gains"], "gains", (R, 4, n), "rules x corners x states")
    if data["common_lyapunov"] is not spec.common_lyapunov:
        raise f.bad("common_lyapunov", data["common_lyapunov"], f"preset.common_lyapunov = {spec.common_lyapunov}")
    if spec.common_lyapunov:
        P = f.array(data["lyapunov"], "lyapunov", (n, n), "states x states")
    else:
        P = f.array(data["lyapunov"], "lyapunov", (R, n, n), "rules x states x states")
    asym = float(np.abs(P - np.swapaxes(P, -1, -2)).max())
    if asym > MATCH_RTOL * float(np.abs(P).max()):
        raise f.error(f"lyapunov: not symmetric (largest |P - P'| = {asym:.3g}, largest |P| ="
                      f" {np.abs(P).max():.3g}): must be symmetric within {MATCH_RTOL:g} of its largest entry")
    gamma = f.number(data["gamma"], "gamma")
    g2 = f.number(data["gamma_squared"], "gamma_squared")
    if abs(g2 - gamma ** 2) > 1e-9 * gamma ** 2:
        raise f.bad("gamma_squared", g2, f"gamma^2 = {gamma ** 2!r}")
    rule_gammas = None
    if data["rule_gammas"] is not None:
        rule_gammas = f.array(data["rule_gammas"], "rule_gammas", (R,), "rules")
        if not np.all(rule_gammas > 0):
            raise f.bad("rule_gammas", data["rule_gammas"], "positive numbers")
        if abs(gamma - rule_gammas.max()) > 1e-9 * gamma:  # gamma is the bound every rule is held to
            raise f.bad("gamma", gamma, f"the largest of rule_gammas ({float(rule_gammas.max())!r})")
    gamma_joint = f.number(data["gamma_joint"], "gamma_joint", optional=True)
    rho = f.number(data["rho"], "rho")
    if spec.rho is not None and spec.comfort_synthesis == "h2":
        if not rho >= spec.rho:  # the analysis raises the level to the largest its Q allows (solve.rho_max)
            raise f.bad("rho", rho, f">= preset.rho = {spec.rho!r}")
    elif spec.rho is not None and rho != spec.rho:
        raise f.bad("rho", rho, f"preset.rho = {spec.rho!r}")
    if spec.rho is None and rho < gamma ** 2 / 4 * spec.road_energy * (1 - 1e-9):
        # eq. (38): the ellipsoid level that guarantees the bounds on a road of that energy
        raise f.bad("rho", rho, f">= gamma^2/4 * preset.road_energy = {gamma ** 2 / 4 * spec.road_energy:.6g}")
    for k in ("solver", "status"):
        if not isinstance(data[k], str):
            raise f.bad(k, data[k], "a string")
    solve_time = f.number(data["solve_time_s"], "solve_time_s", strict=False)
    scaling = f.array(data["scaling"], "scaling", (n,), "states")  # compared with its re-derivation below
    if not isinstance(data["iterations"], list) or not all(isinstance(x, dict) for x in data["iterations"]):
        raise f.bad("iterations", data["iterations"], "a list of objects")
    cert = data["certificate"]
    if not isinstance(cert, dict):
        raise f.bad("certificate", cert, "an object with certified (true or false), failed and checks")
    if "certified" not in cert:
        raise f.error("certificate.certified: missing")
    if not isinstance(cert["certified"], bool):
        raise f.bad("certificate.certified", cert["certified"], "true or false")
    if not isinstance(cert.get("failed"), list) or not all(isinstance(x, str) for x in cert["failed"]):
        raise f.bad("certificate.failed", cert.get("failed"), "a list of check names")
    if not isinstance(cert.get("checks"), dict):
        raise f.bad("certificate.checks", cert.get("checks"), "an object")
    if "covers" in cert and not isinstance(cert["covers"], dict):
        raise f.bad("certificate.covers", cert["covers"], "an object (the fields the certificate was made for)")
    car = FullCar(vehicle)
    model = car.design(spec.road_filter_rad_s) if n == 18 else car.minimal
    r = Realization(model.name, mats["A"], mats["B_u"], mats["B_w"], tuple(states), tuple(disturbance),
                    mats["C_accel"], mats["D_accel"], mats["C_deflection"], model.C_tyre, model.D_tyre_w)
    synthesis = data.get("synthesis", {})
    if not isinstance(synthesis, dict):
        raise f.bad("synthesis", synthesis, "an object")
    if data["solver"] != spec.solver:  # synthesize records the spec's solver (a fallback shows in the status)
        raise f.bad("solver", data["solver"], f"preset.solver = {spec.solver!r}")
    design = Design(gains, gamma, P, r, spec, rho, data["status"], data["solver"], solve_time, scaling,
                    vehicle, iterations=data["iterations"], rule_gammas=rule_gammas, gamma_joint=gamma_joint,
                    synthesis=synthesis)
    return design, vehicle


_AGAIN = "make the design again with 'suspension design' (a --config [design] table sets other spec values)"


def _check_stored_certificate(f: _File, stored: dict[str, Any], fresh: dict[str, Any]) -> None:
    """Every field of the file is the one its certificate was made for, and every number of the
    stored certificate is the recomputed one's (within :data:`CERTIFICATE_RTOL`)."""
    if "covers" not in stored:
        raise f.error("certificate.covers: missing: the file was written by an earlier version, whose certificate"
                      f" does not cover every field (the membership, the spec, the solver's record); {_AGAIN}")
    hit = certificate_mismatch(stored["covers"], fresh["covers"], "covers")
    if hit:
        where, was, now = hit
        field = where.removeprefix("covers.")
        raise f.error(f"{field} = {short_repr(now)}: the certificate was made for {short_repr(was)}"
                      f" (certificate.{where}): the file was changed after it was certified, and is not flown:"
                      f" {_AGAIN}")
    hit = certificate_mismatch({k: v for k, v in stored.items() if k != "covers"},
                               {k: v for k, v in fresh.items() if k != "covers"})
    if hit:
        where, was, now = hit
        raise f.error(f"certificate.{where} = {short_repr(was)}: the certificate re-run on load gives {short_repr(now)}"
                      f" (within {CERTIFICATE_RTOL:g}); the stored certificate is not this design's: {_AGAIN}")


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, bool) or isinstance(b, bool):
        return a is b
    return abs(a - b) <= MATCH_RTOL * max(abs(a), abs(b))


def check_design_vehicle(design: Design, vehicle: VehicleParams, recorded: VehicleParams | None = None,
                         where: str = "design") -> None:
    """Refuse a design whose plant is not ``vehicle``'s.

    Compares the vehicle the design ``recorded`` (field by field, all but
    :data:`SIMULATION_ONLY_FIELDS`, relative tolerance :data:`MATCH_RTOL`), then the design's
    realization (A, B_u, B_w, C_accel, D_accel, C_deflection and the state names) with
    ``vehicle``'s own model, entry by entry within :data:`MATCH_RTOL` of each matrix's largest entry:
    the first catches a design for another car, the second a matrix edited by hand.

    Raises
    ------
    DesignFileError
        Naming the first field or matrix entry that differs, and both values.

    Parameters
    ----------
    design : Design
    vehicle : VehicleParams
        The run's vehicle.
    recorded : VehicleParams, optional
        The vehicle the design was made for (``design.vehicle``).
    where : str
        How messages name the design.

    Returns
    -------
    None

    Examples
    --------
    >>> from suspension.design import DesignCache, preset_spec
    >>> from suspension.model.params import VehicleParams
    >>> design = DesignCache.from_environment().get_or_solve(VehicleParams(), preset_spec("paper"))  # once: ~20 s
    >>> check_design_vehicle(design, VehicleParams())  # the car it was made for: no refusal
    >>> check_design_vehicle(design, VehicleParams(sprung_mass_kg=1500.0))
    Traceback (most recent call last):
    ...
    suspension.exceptions.DesignFileError: design: A[7, 0] = ...: must be this vehicle's ... (within ...
    """
    check_type("design", design, Design, "a suspension.design.Design (synthesize, load_design)")
    check_type("vehicle", vehicle, VehicleParams)
    if recorded is not None:
        check_type("recorded", recorded, VehicleParams)
    if recorded is not None:
        diff = [x.name for x in fields(VehicleParams) if x.name not in SIMULATION_ONLY_FIELDS
                and not _same(getattr(recorded, x.name), getattr(vehicle, x.name))]
        if diff:
            k = diff[0]
            more = f" (and {len(diff) - 1} more: {', '.join(diff[1:])})" if len(diff) > 1 else ""
            raise DesignFileError(
                f"{where}: made for a vehicle with vehicle.{k} = {getattr(recorded, k)!r}, this run has"
                f" {getattr(vehicle, k)!r}{more}; make a design for this vehicle (synthesize with it)")
    r = design.realization
    car = FullCar(vehicle)
    model = car.design(design.spec.road_filter_rad_s) if r.n_states == 18 else car.minimal
    if tuple(r.states) != tuple(model.states):
        raise DesignFileError(f"{where}: states = {short_repr(list(r.states))}: must be this vehicle's"
                              f" {model.n_states} design states {short_repr(list(model.states))}")
    for name in _MATRICES:
        got, want = getattr(r, name), getattr(model, name)
        scale = max(float(np.abs(want).max()), np.finfo(float).tiny)
        err = np.abs(got - want)
        if err.max() > MATCH_RTOL * scale:
            idx = tuple(int(i) for i in np.unravel_index(np.argmax(err), err.shape))
            raise DesignFileError(
                f"{where}: {name}{list(idx)} = {float(got[idx])!r}: must be this vehicle's {float(want[idx])!r} (within"
                f" {MATCH_RTOL:g} of the matrix's largest entry, {scale:.4g}); the matrices are not this"
                " vehicle's (edited, or made for another model)")


def load_design(path: str | Path, vehicle: VehicleParams | None = None, *, uncertified_ok: bool = False) -> Design:
    """Read a design file, check it against ``vehicle`` and re-run its certificate.

    Every field's type and shape is checked; the :class:`Design` is rebuilt from the file (spec
    from ``preset`` through :meth:`HinfSpec.from_dict`, realization from the stored matrices);
    :func:`check_design_vehicle` compares it with ``vehicle`` (default: the paper's Table 2 car);
    :func:`certify` is run on it again (once per file content in a process: loading the same
    bytes again in one process reuses that recomputed certificate). The stored certificate is never
    trusted: the recomputed one decides, and the stored one must equal it (numbers within
    :data:`~suspension.design.certificate.CERTIFICATE_RTOL`), its ``covers`` record included: every
    field the checks do not test (the spec with its membership, the bounds, the vehicle, the
    solver's record) must be the one the certificate was made for. ``scaling`` is re-derived from
    the realization and ``solver`` must be the spec's.

    Parameters
    ----------
    path : str or Path
        A JSON file written by :func:`save_design` (``suspension design``).
    vehicle : VehicleParams, optional
        The vehicle the design will control.
    uncertified_ok : bool
        Return a design whose recomputed certificate fails (``certified`` False) instead of
        refusing it: for a study of what an uncertified design does; the registry makes no
        controller from it.

    Returns
    -------
    Design
        The rebuilt design, the same type :func:`~suspension.design.synthesize` returns, with the
        recomputed certificate, ``vehicle`` the one the file records, ``source_sha256`` the hash of
        the file's bytes and ``source_path`` the file.

    Raises
    ------
    DesignFileError
        The file is unreadable, not UTF-8 JSON, has a missing, unknown or malformed field, is
        for another vehicle or model, or contradicts its recomputed certificate.
    NotCertifiedError
        The recomputed certificate fails.

    Examples
    --------
    >>> from suspension.design import DesignCache, preset_spec
    >>> from suspension.model.params import VehicleParams
    >>> design = DesignCache.from_environment().get_or_solve(VehicleParams(), preset_spec("paper"))  # once: ~20 s
    >>> import tempfile, pathlib
    >>> from suspension.design import save_design
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "paper.json"
    >>> save_design(design, path)
    >>> d = load_design(path)  # checked and re-certified on load
    >>> d.certified, d.n_rules, d.source_path == str(path)
    (True, 16, True)
    """
    path = Path(check_path("path", path))
    if vehicle is not None:
        check_type("vehicle", vehicle, VehicleParams)
    if not isinstance(uncertified_ok, bool):
        raise ParameterTypeError(f"uncertified_ok = {uncertified_ok!r}: must be True or False")
    f = _File(str(path))
    try:
        raw = read_input(path, "design")  # a regular file of bounded size: never /dev/zero, never a FIFO
    except ParameterError as exc:
        raise DesignFileError(str(exc)) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise f.error(f"not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start}); must be the"
                      " JSON that 'suspension design' writes") from None
    try:
        data = json.loads(text, parse_constant=_no_constant, parse_int=_json_int)
    except json.JSONDecodeError as exc:
        raise f.error(f"not valid JSON ({exc.msg}, line {exc.lineno})") from None
    except ValueError as exc:  # NaN, Infinity: not JSON numbers
        raise f.error(f"not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise f.error(f"must hold a JSON object, not {type(data).__name__}")
    design, recorded = _read_design(data, f.where)
    check_design_vehicle(design, vehicle or VehicleParams(), recorded, where=f"design file {f.where!r}")
    want = np.diag(scale(design.realization).S)  # the scaling is the realization's, re-derived
    bad = np.abs(design.scaling - want) > MATCH_RTOL * np.abs(want).max()
    if bad.any():
        i = int(np.argmax(bad))
        raise f.bad(f"scaling[{i}]", float(design.scaling[i]), f"the realization's own scaling, {float(want[i])!r}")
    digest = hashlib.sha256(raw).hexdigest()
    cert = _CERTIFIED.certificate(digest, design)  # recomputed once per file content and process
    if not cert["certified"] and not uncertified_ok:
        raise NotCertifiedError(f"design file {f.where!r}: the certificate re-run on load fails:"
                                f" {failed_checks(cert)}; an uncertified design is never used")
    if data["certificate"]["certified"] is not cert["certified"]:
        raise f.error(f"certificate.certified = {data['certificate']['certified']}, but the certificate re-run on"
                      f" load {'passes' if cert['certified'] else 'fails'}: the file"
                      " contradicts itself; write it again with 'suspension design'")
    _check_stored_certificate(f, data["certificate"], cert)
    return replace(design, certificate=cert, source_sha256=digest, source_path=f.where)
