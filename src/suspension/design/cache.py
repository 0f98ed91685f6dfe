"""The design cache: an explicit object (:class:`DesignCache`) that applications create.

The library has no default cache location and never writes one on its own: the CLI, the paper's
reproduction (an application) and a study's parent process make a cache, usually with
:meth:`DesignCache.from_environment`, and hand designs to the controllers.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from suspension.design import solve
from suspension.design.certificate import failed_checks
from suspension.design.files import design_text, load_design, save_design
from suspension.design.record import Design, spec_hash
from suspension.design.spec import HinfSpec
from suspension.exceptions import DesignError, NotCertifiedError, ParameterTypeError
from suspension.model.params import VehicleParams
from suspension.validation import check_callable, check_path

__all__ = ["DesignCache", "CACHE_ENV"]

#: The environment variable :meth:`DesignCache.from_environment` reads.
CACHE_ENV = "SUSPENSION_CACHE"

_log = logging.getLogger(__name__)


class DesignCache:
    """Certified designs kept as design files in one directory, one file per (vehicle, spec).

    A cache without a file of its own for a (vehicle, spec) uses the design shipped with the package
    for it, when there is one (:mod:`suspension.design.shipped`: the presets' designs for the default
    car), before it solves. Every file, its own or shipped, is loaded with
    :func:`~suspension.design.load_design`: checked against the vehicle and re-certified.

    Parameters
    ----------
    path : str or Path
        The directory (created on the first write).
    shipped : bool
        Use the shipped designs (default True).

    Examples
    --------
    >>> import tempfile
    >>> from suspension.design import DesignCache, preset_spec
    >>> from suspension.model.params import VehicleParams
    >>> cache = DesignCache(tempfile.mkdtemp())
    >>> cache.path_for(VehicleParams(), preset_spec("paper")).name.startswith("design-paper-")
    True
    >>> design = cache.get_or_solve(VehicleParams(), preset_spec("paper"))  # shipped: loaded, not solved
    >>> design.source_path == str(cache.shipped_path_for(VehicleParams(), preset_spec("paper")))
    True
    """

    def __init__(self, path: str | Path, *, shipped: bool = True) -> None:
        self.path = Path(check_path("path", path))
        if not isinstance(shipped, bool):
            raise ParameterTypeError(f"shipped = {shipped!r}: must be True or False")
        self.shipped = shipped

    def __repr__(self) -> str:
        return f"DesignCache({str(self.path)!r}{'' if self.shipped else ', shipped=False'})"

    @classmethod
    def from_environment(cls, *, shipped: bool = True) -> DesignCache:
        """The cache applications use: ``$SUSPENSION_CACHE``, else ``~/.cache/suspension``.

        Parameters
        ----------
        shipped : bool
            Use the shipped designs (default True).

        Returns
        -------
        DesignCache

        Examples
        --------
        >>> DesignCache.from_environment().path.name != ""
        True
        """
        return cls(os.environ.get(CACHE_ENV) or Path.home() / ".cache" / "suspension", shipped=shipped)

    def path_for(self, vehicle: VehicleParams, spec: HinfSpec) -> Path:
        """The file that holds the design for (``vehicle``, ``spec``).

        Parameters
        ----------
        vehicle : VehicleParams
        spec : HinfSpec

        Returns
        -------
        Path
        """
        key = spec_hash(vehicle, spec)  # checks both arguments first
        return self.path / f"design-{spec.name}-{key}.json"

    def shipped_path_for(self, vehicle: VehicleParams, spec: HinfSpec) -> Path | None:
        """The shipped design file for (``vehicle``, ``spec``), or None (none shipped, or ``shipped`` off).

        Parameters
        ----------
        vehicle : VehicleParams
        spec : HinfSpec

        Returns
        -------
        Path or None
        """
        from suspension.design.shipped import shipped_path

        return shipped_path(vehicle, spec) if self.shipped else None

    def lookup(self, vehicle: VehicleParams, spec: HinfSpec, *, uncertified_ok: bool = False) -> Design | None:
        """The design for (``vehicle``, ``spec``) from the cache's own file, else the shipped one, or
        None when neither exists or verifies; nothing is solved or written.

        Parameters
        ----------
        vehicle : VehicleParams
        spec : HinfSpec
        uncertified_ok : bool
            Return a design that fails its certificate (see :meth:`get_or_solve`).

        Returns
        -------
        Design or None
            Its ``source_path`` says which file it came from.

        Raises
        ------
        NotCertifiedError
            The shipped design is shipped as not certified and re-certified so (the spec gives no
            certified design; solving it again would not either), and ``uncertified_ok`` is False.
        """
        path = self.path_for(vehicle, spec)
        if path.exists():
            try:
                return load_design(path, vehicle, uncertified_ok=uncertified_ok)
            except DesignError:
                pass  # edited, truncated, another version's: never used
        shipped = self.shipped_path_for(vehicle, spec)
        if shipped is not None:
            try:
                return load_design(shipped, vehicle, uncertified_ok=uncertified_ok)
            except DesignError as exc:
                if isinstance(exc, NotCertifiedError) and _stored_verdict(shipped) is False:
                    raise  # shipped as uncertified, and re-certified so: a solve would not do better
                _log.warning("shipped design %s not used: %s", shipped.name, exc)  # stale: solved instead
        return None

    def get_or_solve(self, vehicle: VehicleParams, spec: HinfSpec,
                     on_solve: Callable[[HinfSpec], None] | None = None, *,
                     uncertified_ok: bool = False) -> Design:
        """The design for (``vehicle``, ``spec``) from the cache (or shipped), solved and stored once.

        Loaded with :func:`~suspension.design.load_design` like any file, so checked against
        ``vehicle`` and re-certified on every call. A cache entry that fails those checks (edited,
        truncated, written by another version) is never used: the shipped design is used, or it is
        solved again and replaced. Processes sharing a cache (a test run's workers, a study's)
        solve a missing design once: the first takes a lock on it, the others wait and load its file.

        Parameters
        ----------
        vehicle : VehicleParams
        spec : HinfSpec
        on_solve : callable, optional
            Called with ``spec`` before a solve (which takes seconds to minutes): the CLI says so.
        uncertified_ok : bool
            Store and return a design that fails its certificate (``design.certified`` False), for
            a study that shows what an uncertified design does (the report's trade-off); no
            controller is made from it by the registry.

        Returns
        -------
        Design
            Certified (unless ``uncertified_ok``), with ``source_sha256`` the hash of the file.

        Raises
        ------
        DesignError
            The LMIs are infeasible (with a diagnosis).
        NotCertifiedError
            The solved design fails its certificate; it is not stored.
        """
        path = self.path_for(vehicle, spec)
        if on_solve is not None:
            check_callable("on_solve", on_solve, "a callable (spec) -> None")
        if not isinstance(uncertified_ok, bool):
            raise ParameterTypeError(f"uncertified_ok = {uncertified_ok!r}: must be True or False")
        found = self.lookup(vehicle, spec, uncertified_ok=uncertified_ok)
        if found is not None:
            return found
        with _locked(path):
            if path.exists():  # another process solved it while this one waited
                try:
                    return load_design(path, vehicle, uncertified_ok=uncertified_ok)
                except DesignError:
                    pass  # solved again below; the fresh file is loaded and checked the same way
            if on_solve is not None:
                on_solve(spec)
            design = solve.synthesize(vehicle, spec)  # through the module: a test can stand in for the solver
            if not design.certified and not uncertified_ok:
                raise NotCertifiedError(f"the {spec.name} design is not certified (failed:"
                                        f" {failed_checks(design.certificate)}); it is not used")
            try:
                save_design(design, path)
            except OSError as exc:  # a full or read-only cache: the solve is not lost, it is used from memory
                import hashlib
                from dataclasses import replace

                _log.warning("design cache %s: the design cannot be stored (%s); it is used without being"
                             " cached", path, exc.strerror or exc)
                return replace(design, source_sha256=hashlib.sha256(design_text(design).encode()).hexdigest())
        return load_design(path, vehicle, uncertified_ok=uncertified_ok)

    def store(self, design: Design) -> Path:
        """Write a certified ``design`` into the cache, where :meth:`get_or_solve` finds it.

        Parameters
        ----------
        design : Design
            Certified, with its ``vehicle``.

        Returns
        -------
        Path

        Raises
        ------
        NotCertifiedError
            ``design`` is not certified.
        """
        if not design.certified:
            raise NotCertifiedError(f"the {design.spec.name} design is not certified; the cache keeps certified"
                                    " designs only")
        path = self.path_for(design.vehicle, design.spec)
        save_design(design, path)
        return path


def _stored_verdict(path: Path) -> bool | None:
    """The ``certified`` verdict a design file states for itself (None when it states none)."""
    import json

    try:
        verdict = json.loads(path.read_text(encoding="utf-8")).get("certificate", {}).get("certified")
    except (OSError, ValueError, AttributeError):
        return None
    return verdict if isinstance(verdict, bool) else None


@contextmanager
def _locked(path: Path) -> Iterator[None]:
    """An exclusive lock on ``path``'s design (a ``.lock`` file beside it) while it is solved."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock (two processes may then solve the same design)
        yield
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path.with_suffix(".lock"), "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)
