"""The design cache: an explicit object (:class:`DesignCache`) that applications create.

The library has no default cache location and never writes one on its own: the CLI, the paper's
reproduction (an application) and a study's parent process make a cache, usually with
:meth:`DesignCache.from_environment`, and hand designs to the controllers.
"""

from __future__ import annotations

import os
from collections.abc import Callable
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


class DesignCache:
    """Certified designs kept as design files in one directory, one file per (vehicle, spec).

    Parameters
    ----------
    path : str or Path
        The directory (created on the first write).

    Examples
    --------
    >>> import tempfile
    >>> from suspension.design import DesignCache, preset_spec
    >>> from suspension.model.params import VehicleParams
    >>> cache = DesignCache(tempfile.mkdtemp())
    >>> cache.path_for(VehicleParams(), preset_spec("paper")).name.startswith("design-paper-")
    True
    >>> design = cache.get_or_solve(VehicleParams(), preset_spec("paper"))  # doctest: +SKIP
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(check_path("path", path))

    def __repr__(self) -> str:
        return f"DesignCache({str(self.path)!r})"

    @classmethod
    def from_environment(cls) -> DesignCache:
        """The cache applications use: ``$SUSPENSION_CACHE``, else ``~/.cache/suspension``.

        Returns
        -------
        DesignCache

        Examples
        --------
        >>> DesignCache.from_environment().path.name != ""
        True
        """
        return cls(os.environ.get(CACHE_ENV) or Path.home() / ".cache" / "suspension")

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

    def get_or_solve(self, vehicle: VehicleParams, spec: HinfSpec,
                     on_solve: Callable[[HinfSpec], None] | None = None, *,
                     uncertified_ok: bool = False) -> Design:
        """The design for (``vehicle``, ``spec``) from the cache, solved and stored once.

        Loaded with :func:`~suspension.design.load_design` like any file, so checked against
        ``vehicle`` and re-certified on every call. A cache entry that fails those checks (edited,
        truncated, written by another version) is never used: it is solved again and replaced.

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
            Certified (unless ``uncertified_ok``), with ``source_sha256`` the hash of the cache file.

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
        if path.exists():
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
            import logging
            from dataclasses import replace

            logging.getLogger(__name__).warning("design cache %s: the design cannot be stored (%s); it is used"
                                                " without being cached", path, exc.strerror or exc)
            return replace(design, source_sha256=hashlib.sha256(design_text(design).encode()).hexdigest())
        return load_design(path, vehicle, uncertified_ok=uncertified_ok)
