"""T-S fuzzy rules of the paper's Table 1 and their memberships (the PDC controller that blends
them is :class:`suspension.controllers.pdc.PDCController`).

Each corner's premise is its suspension deflection ``h_i``. ``M1(h)`` is the membership of
"weight the acceleration" (lambda_i = 1), ``M0 = 1 - M1`` of "weight the deflection" (lambda_i = 0).
The paper's Fig. 2 (the membership shape) is missing from the text, so the shape and breakpoints
are parameters: ``M1 = 1`` for ``|h| <= low_m``, ``0`` for ``|h| >= high_m`` and a smooth
half-cosine (or a straight line) between. A rule's weight is ``h_j = prod_i M_{lambda_i^j}(h_i)``;
the 16 weights are non-negative and sum to 1 for every state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from suspension.exceptions import ParameterError
from suspension.model.params import VehicleParams
from suspension.validation import check_number

__all__ = ["RULES", "Membership", "rule_weights", "check_membership_for"]

# Table 1, rules 1..16, premise lambda per corner FR FL RR RL.
RULES = np.array([
    [1, 1, 1, 1], [1, 1, 1, 0], [1, 1, 0, 1], [1, 1, 0, 0],
    [1, 0, 0, 0], [1, 0, 0, 1], [1, 0, 1, 0], [1, 0, 1, 1],
    [0, 1, 1, 1], [0, 1, 1, 0], [0, 1, 0, 1], [0, 1, 0, 0],
    [0, 0, 0, 0], [0, 0, 0, 1], [0, 0, 1, 0], [0, 0, 1, 1],
], dtype=float)


@dataclass(frozen=True)
class Membership:
    """Membership of the acceleration-weighted rule on a corner's deflection (m).

    Parameters
    ----------
    low_m, high_m : float
        Below ``low_m`` of deflection the rule weights acceleration fully, above ``high_m`` not
        at all (0 <= low_m < high_m, m).
    shape : str
        ``cosine`` (smooth) or ``linear`` between them.

    Raises
    ------
    ParameterError
        A bound that is not a finite number >= 0, ``high_m <= low_m``, or an unknown shape.

    Examples
    --------
    >>> import numpy as np
    >>> Membership().accel(np.array([0.0, 0.04, 0.1])).round(3).tolist()
    [1.0, 0.5, 0.0]
    """

    low_m: float = 0.02
    high_m: float = 0.06
    shape: str = "cosine"

    def __post_init__(self) -> None:
        for name in ("low_m", "high_m"):
            check_number(f"membership.{name}", getattr(self, name), lo=0.0, strict=False, unit="m", whole=True)
        if self.high_m <= self.low_m:
            raise ParameterError(f"membership.high_m = {self.high_m!r}: must be > low_m = {self.low_m!r}")
        if self.shape not in ("cosine", "linear"):
            raise ParameterError(f"membership.shape = {self.shape!r}: must be 'cosine' or 'linear'")

    def accel(self, h: np.ndarray) -> np.ndarray:
        """M1(h): 1 at small |h|, 0 near the rattle limit.

        Parameters
        ----------
        h : array_like
            Suspension deflections (m), any shape.

        Returns
        -------
        ndarray
            The acceleration rule's membership in [0, 1], shaped like ``h``: 1 for ``|h| <=
            low_m``, 0 for ``|h| >= high_m``.
        """
        h = np.asarray(h, dtype=float)
        from suspension import core  # the compiled core only where it runs (a spec needs none)

        return core.membership_batch(np.ascontiguousarray(h), self.low_m, self.high_m, self.shape_code)

    @property
    def shape_code(self) -> int:
        """The shape as the compiled core codes it (``core.SHAPE_COSINE`` / ``core.SHAPE_LINEAR``)."""
        from suspension import core

        return core.SHAPE_LINEAR if self.shape == "linear" else core.SHAPE_COSINE


def rule_weights(deflection: np.ndarray, membership: Membership, rules: np.ndarray = RULES) -> np.ndarray:
    """Blend weights ``(..., n_rules)`` from corner deflections ``(..., 4)``.

    Parameters
    ----------
    deflection : ndarray
        Suspension deflections (m), last axis the corners FR, FL, RR, RL.
    membership : Membership
        The premise membership.
    rules : ndarray
        (R, 4) premises: 1 weights a corner's acceleration, 0 its deflection (default Table 1).

    Returns
    -------
    ndarray
        ``(..., R)`` weights, summing to 1 over the rules.

    Examples
    --------
    >>> import numpy as np
    >>> w = rule_weights(np.array([0.0, 0.04, 0.1, 0.0]), Membership())
    >>> w.shape, round(float(w.sum()), 12)
    ((16,), 1.0)
    """
    h = np.asarray(deflection, dtype=float)
    lam = np.ascontiguousarray(rules, dtype=float).reshape(-1, 4)
    from suspension import core

    w = core.rule_weights_batch(np.ascontiguousarray(h.reshape(-1, 4)), membership.low_m, membership.high_m,
                                membership.shape_code, lam)
    return w.reshape(h.shape[:-1] + (lam.shape[0],))




def check_membership_for(membership: Membership, vehicle: VehicleParams, where: str = "membership") -> None:
    """Refuse breakpoints beyond ``vehicle``'s rattle limit: the rule that weights the deflection
    would take over only after the bump stop is hit, where the suspension has no stroke left. A
    vehicle made with ``allow_implausible=True`` (``[research]``) lets them through.

    Parameters
    ----------
    membership : Membership
    vehicle : VehicleParams
    where : str
        How the message names the breakpoints (``design.membership``, ``design file 'd.json'``).

    Raises
    ------
    ParameterError
        ``membership.high_m`` above ``vehicle.rattle_limit_m``.

    Examples
    --------
    >>> from suspension.model.params import VehicleParams
    >>> check_membership_for(Membership(0.02, 0.06), VehicleParams(rattle_limit_m=0.05))
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: membership.high_m = 0.06 m: beyond the rattle limit ... = 0.05 m, ...
    """
    from suspension.model.params import RESEARCH_SWITCH
    from suspension.validation import check_type

    check_type("membership", membership, Membership)
    check_type("vehicle", vehicle, VehicleParams)
    if membership.high_m > vehicle.rattle_limit_m and not getattr(vehicle, "allow_implausible", False):
        raise ParameterError(
            f"{where}.high_m = {membership.high_m:g} m: beyond the rattle limit vehicle.rattle_limit_m ="
            f" {vehicle.rattle_limit_m:g} m, so the clearance rule would take over only past the bump stop;"
            f" must be <= the rattle limit (set [design.membership] low_m and high_m, or choose the clearance"
            f" preset, whose breakpoints are fractions of the limit); {RESEARCH_SWITCH}")
