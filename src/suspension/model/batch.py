"""CarBatch (moved from suspension.simulation.engine)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from suspension.model.params import VehicleParams
from suspension.model.plant import FullCar

__all__ = ['CarBatch']


class CarBatch:
    """Per-scenario physical parameters as arrays with a leading batch axis."""

    def __init__(self, params: VehicleParams | Sequence[VehicleParams], n: int | None = None) -> None:
        plist = [params] if isinstance(params, VehicleParams) else list(params)
        if n is not None and len(plist) == 1:
            plist = plist * n
        self.params = plist
        cars = [FullCar(p) for p in plist]
        self.cars = cars
        self.n = len(cars)
        stack = np.stack
        self.T = stack([c.T for c in cars])  # (N,4,3)
        self.inv_body = stack([1.0 / c.body_inertia for c in cars])  # (N,3)
        self.inv_mu = stack([1.0 / c.m_u for c in cars])
        self.k_s = stack([c.k_s for c in cars])
        self.c_s = stack([c.c_s for c in cars])
        self.k_t = stack([c.k_t for c in cars])
        self.limit = np.array([p.rattle_limit_m for p in plist])[:, None]
        self.k_bs = np.array([p.bumpstop_stiffness_npm if p.bump_stops else 0.0 for p in plist])[:, None]
        self.c_bs = np.array([p.bumpstop_damping_nspm if p.bump_stops else 0.0 for p in plist])[:, None]
        self.static_tyre = stack([c.static_tyre_load_n for c in cars])
        # Without lift-off the tyre force may go below -static load: use -inf as the floor.
        self.tyre_floor = np.where(np.array([p.tyre_liftoff for p in plist])[:, None],
                                   -self.static_tyre, -np.inf)
        self.wheelbase = np.array([p.a_m + p.b_m for p in plist])
        self.same_geometry = all(p.a_m + p.b_m == plist[0].a_m + plist[0].b_m for p in plist)

    def forces(self, x: np.ndarray, u: np.ndarray, y0: np.ndarray) -> dict[str, np.ndarray]:
        """Corner quantities and accelerations for states ``x`` (N,14), forces ``u``, road ``y0``."""
        qb, zu, qbd, zud = x[:, 0:3], x[:, 3:7], x[:, 7:10], x[:, 10:14]
        ys = np.einsum("nij,nj->ni", self.T, qb)
        ysd = np.einsum("nij,nj->ni", self.T, qbd)
        d, dd = ys - zu, ysd - zud
        over = np.abs(d) - self.limit
        contact = over > 0
        f_bs = np.where(contact, -self.k_bs * np.sign(d) * over - self.c_bs * dd, 0.0)
        f_corner = -self.k_s * d - self.c_s * dd + u + f_bs  # on the body, up positive
        f_tyre = np.maximum(self.k_t * (y0 - zu), self.tyre_floor)
        qbdd = np.einsum("nij,ni->nj", self.T, f_corner) * self.inv_body
        zudd = (f_tyre - f_corner) * self.inv_mu
        ysdd = np.einsum("nij,nj->ni", self.T, qbdd)
        return {"qbdd": qbdd, "zudd": zudd, "ysdd": ysdd, "deflection": d, "deflection_rate": dd,
                "tyre_force": f_tyre, "tyre_load": self.static_tyre + f_tyre,
                "bumpstop_force": f_bs, "contact": contact}


