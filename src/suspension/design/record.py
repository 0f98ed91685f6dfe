"""The :class:`Design` record: gains, certificate and the vehicle they were made for."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from suspension.design.spec import HinfSpec
from suspension.model.params import VehicleParams
from suspension.model.plant import Realization
from suspension.validation import check_type

__all__ = ["Design", "spec_hash"]

@dataclass(frozen=True, eq=False)
class Design:
    """A certified-or-not LMI design: gains plus everything needed to check and reuse them.

    Frozen: the certificate is computed before the record is made (:func:`~suspension.design.synthesize`,
    :func:`~suspension.design.load_design`), so a design never changes after its check. ``vehicle``
    is the car it was made for; ``source_sha256`` and ``source_path`` name the file it was loaded
    from (None for a design fresh from the solver). Compared by identity (it holds arrays).

    Attributes
    ----------
    gains : ndarray (R, 4, n)
        Each rule's gain in SI: ``u [N] = K x_design``.
    gamma : float
        The largest rule bound (dimensionless, the H-inf bound on the weighted accelerations).
    lyapunov : ndarray (n, n) or (R, n, n)
        P (SI): one common matrix, or one per rule.
    realization : Realization
        The design model the LMIs were posed on.
    spec : HinfSpec
    rho : float
        The invariant-set level the rattle and force bounds hold on.
    status, solver : str
        The solver's status and name.
    solve_time_s : float
        Total solver wall time.
    scaling : ndarray (n,)
        The state scaling's diagonal (:class:`~suspension.design.lmis.Scaled`).
    vehicle : VehicleParams
        The car the design was made for.
    certificate : dict
        :func:`~suspension.design.certify`'s record.
    iterations : list of dict
        The bisection's steps, if rho was bisected.
    rule_gammas : ndarray (R,) or None
        Each rule's own bound over its performance rows.
    gamma_joint : float or None
        The paper's joint gamma (common Q, acceleration rows).
    synthesis : dict
        How the gains were made when not by the LMIs alone (the structured H2 synthesis: each gain's
        bounds and its ratios to the passive car on the design model); empty for an LMI design.
    source_sha256, source_path : str or None
        The file it was loaded from.

    Examples
    --------
    >>> from suspension.design import DesignCache, preset_spec
    >>> from suspension.model.params import VehicleParams
    >>> d = DesignCache.from_environment().get_or_solve(VehicleParams(), preset_spec("paper"))  # once: ~20 s
    >>> d.certified, d.gains.shape
    (True, (16, 4, 18))
    """

    gains: np.ndarray  # (R,4,n) in SI: u [N] = K x_design
    gamma: float
    lyapunov: np.ndarray  # P (n,n) or (R,n,n), SI
    realization: Realization
    spec: HinfSpec
    rho: float
    status: str
    solver: str
    solve_time_s: float
    scaling: np.ndarray  # diag of S
    vehicle: VehicleParams
    certificate: dict[str, Any] = field(default_factory=dict)
    iterations: list[dict[str, float]] = field(default_factory=list)
    rule_gammas: np.ndarray | None = None  # each rule's own bound over its rows
    gamma_joint: float | None = None  # the paper's joint gamma (common Q, acceleration rows)
    synthesis: dict[str, Any] = field(default_factory=dict)  # how the gains were made, when not by the LMIs alone
    source_sha256: str | None = None  # sha256 of the file's bytes, when loaded from one
    source_path: str | None = None

    @property
    def certified(self) -> bool:
        """Whether the certificate this record carries passed."""
        return bool(self.certificate.get("certified", False))

    @property
    def rules(self) -> np.ndarray:
        """The rule table (R, 4) as floats: 1 weights the corner's acceleration, 0 its deflection."""
        return np.array(self.spec.rules, dtype=float)

    @property
    def n_rules(self) -> int:
        """The number of rules (1 for ``hinf``, 16 for ``fuzzy-hinf``)."""
        return int(self.gains.shape[0])

    def to_json(self) -> dict[str, Any]:
        """The design file's fields (what :func:`~suspension.design.save_design` writes).

        Returns
        -------
        dict
            JSON-ready fields; the vehicle is :attr:`vehicle`.
        """
        r = self.realization
        return {
            "format": "suspension-design/1",
            "states": list(r.states), "disturbance": list(r.disturbance),
            "corners": ["FR", "FL", "RR", "RL"],
            "A": r.A.tolist(), "B_u": r.B_u.tolist(), "B_w": r.B_w.tolist(),
            "C_accel": r.C_accel.tolist(), "D_accel": r.D_accel.tolist(),
            "C_deflection": r.C_deflection.tolist(),
            "rules": [list(x) for x in self.spec.rules],
            "gains": self.gains.tolist(), "gamma": self.gamma, "gamma_squared": self.gamma ** 2,
            "gamma_joint": self.gamma_joint,
            "rule_gammas": None if self.rule_gammas is None else self.rule_gammas.tolist(),
            "lyapunov": self.lyapunov.tolist(), "common_lyapunov": self.spec.common_lyapunov,
            "rho": self.rho, "solver": self.solver, "status": self.status,
            "solve_time_s": self.solve_time_s, "scaling": self.scaling.tolist(),
            "certificate": self.certificate, "iterations": self.iterations,
            # an LMI design has no synthesis record: its file is as before the H2 synthesis existed
            **({"synthesis": self.synthesis} if self.synthesis else {}),
            "preset": self.spec.to_dict(), "vehicle": self.vehicle.to_dict(),
        }


def spec_hash(vehicle: VehicleParams, spec: HinfSpec) -> str:
    """A short hash of (vehicle, spec): the key of a cached design.

    Examples
    --------
    >>> from suspension.design import preset_spec
    >>> from suspension.model.params import VehicleParams
    >>> len(spec_hash(VehicleParams(), preset_spec("paper")))
    16

    Parameters
    ----------
    vehicle : VehicleParams
    spec : HinfSpec

    Returns
    -------
    str
        16 hex digits.
    """
    check_type("vehicle", vehicle, VehicleParams)
    check_type("spec", spec, HinfSpec, "a suspension.design.HinfSpec (preset_spec(name))")
    blob = json.dumps({"v": vehicle.to_dict(), "s": spec.to_dict(), "fmt": 1}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]
