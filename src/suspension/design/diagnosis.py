"""Why the LMIs are infeasible, and which bound would make them feasible (:func:`diagnose`)."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from suspension.design.lmis import Scaled, scale
from suspension.design.solve import stage1
from suspension.design.spec import HinfSpec
from suspension.model.params import VehicleParams
from suspension.model.plant import FullCar, Realization

__all__ = ["diagnose"]

# --------------------------------------------------------------------------------- diagnostics
def _min_bound(sc: Scaled, spec: HinfSpec, rules: np.ndarray, rho: float, fixed_t: float | None,
               field_name: str, rel_tol: float = 0.05) -> float | None:
    """Smallest ``delta_m`` or ``sigma_n`` that makes the LMIs feasible, by bisection on
    feasibility problems (minimizing the bound directly is numerically fragile once it binds)."""
    asked = getattr(spec, field_name)

    def ok(v: float) -> bool:
        return stage1(sc, replace(spec, **{field_name: v}), rules, rho, fixed_t=fixed_t)[0] is not None

    if ok(asked):  # feasible as asked: shrink until it is not
        hi, lo = asked, asked / 4
        for _ in range(10):
            if not ok(lo):
                break
            hi, lo = lo, lo / 4
        else:
            return float(lo)
    else:  # grow until it is
        lo, hi = asked, asked * 4
        for _ in range(10):
            if ok(hi):
                break
            lo, hi = hi, hi * 4
        else:
            return None
    while hi - lo > rel_tol * hi:  # geometric bisection: lo infeasible, hi feasible
        mid = float(np.sqrt(lo * hi))
        if ok(mid):
            hi = mid
        else:
            lo = mid
    return float(hi)


def diagnose(vehicle: VehicleParams | None, spec: HinfSpec, realization: Realization | None = None,
             rho: float | None = None, gamma_squared: float | None = None) -> dict[str, Any]:
    """Which family makes the LMIs infeasible, and what bound would restore feasibility.

    Drops the rattle (27) and force (28) families in turn (the H-infinity family (26) cannot be
    infeasible through gamma, which is free, only through the saturation sector), and computes the
    smallest feasible ``delta`` (with (28) kept) and ``sigma`` (with (27) kept). With
    ``gamma_squared`` given (rho taken from the road), gamma is held there: feasibility problems.

    Parameters
    ----------
    vehicle : VehicleParams or None
    spec : HinfSpec
    realization : Realization, optional
    rho : float, optional
    gamma_squared : float, optional

    Returns
    -------
    dict
        ``feasible_as_asked``, ``feasible_without_rattle``, ``feasible_without_force``,
        ``feasible_stability_only``, ``min_delta_m``, ``min_sigma_n`` and a ``summary`` sentence.

    Examples
    --------
    >>> from suspension.design import diagnose, preset_spec
    >>> diagnose(None, preset_spec("paper"))["summary"]  # doctest: +SKIP
    'Diagnosis: feasible as asked; ...'
    """
    from suspension.validation import check_type

    vehicle = VehicleParams() if vehicle is None else check_type("vehicle", vehicle, VehicleParams)
    check_type("spec", spec, HinfSpec, "a suspension.design.HinfSpec (preset_spec(name))")
    if realization is not None:
        check_type("realization", realization, Realization)
    r = realization or FullCar(vehicle).design(spec.road_filter_rad_s)
    rules = np.array(spec.rules, dtype=float)
    sc = scale(r)
    if rho is None:
        rho = spec.rho if spec.rho is not None else spec.road_energy / 4
    ft = None if gamma_squared is None else gamma_squared / (4 * sc.t0)
    out: dict[str, Any] = {"rho": rho, "gamma_squared": gamma_squared}

    def ok(**kw) -> bool:
        return stage1(sc, spec, rules, rho, fixed_t=ft, **kw)[0] is not None

    out["feasible_as_asked"] = ok()
    out["feasible_without_rattle"] = ok(rattle=False)
    out["feasible_without_force"] = ok(force=False)
    out["feasible_stability_only"] = ok(hinf=False, rattle=False, force=False)
    out["min_delta_m"] = _min_bound(sc, spec, rules, rho, ft, "delta_m")
    out["min_sigma_n"] = _min_bound(sc, spec, rules, rho, ft, "sigma_n")
    parts = []
    if out["feasible_as_asked"]:
        parts.append("feasible as asked")
    elif not out["feasible_stability_only"]:
        parts.append("not even stability under the saturation sector is feasible: raise epsilon or kappa")
    elif out["feasible_without_rattle"] and not out["feasible_without_force"]:
        parts.append("the rattle-space bound (27) makes them infeasible")
    elif out["feasible_without_force"] and not out["feasible_without_rattle"]:
        parts.append("the force bound (28) makes them infeasible")
    elif out["feasible_without_force"] and out["feasible_without_rattle"]:
        parts.append("(27) and (28) are each feasible alone but not together")
    else:
        parts.append("infeasible with either (27) or (28) dropped")
    if out["min_delta_m"] is not None:
        parts.append(f"smallest feasible delta = {out['min_delta_m']:.4g} m (asked {spec.delta_m:g} m)")
    if out["min_sigma_n"] is not None:
        parts.append(f"smallest feasible sigma = {out['min_sigma_n']:.4g} N (asked {spec.sigma_n:g} N)")
    out["summary"] = "Diagnosis: " + "; ".join(parts) + "."
    return out
