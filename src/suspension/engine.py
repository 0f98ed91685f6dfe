"""Fixed-step RK4 integration of plant + inner loops + outer controller, a batch at once.

The state of scenario ``k`` is ``[x (14), s (inner-loop states)]``. At each step the outer
controller sees ``x`` and the road under each corner and returns four desired corner forces,
held constant over the step (zero-order hold). The inner loop (an ideal actuator, or a hydraulic
actuator under ARC or backstepping) turns desired into actual force inside the RK4 stages. All
arithmetic is numpy over the batch axis: no Python work per scenario per step (roads are sampled
per scenario once per block of steps).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .params import ParameterError, VehicleParams
from .plant import FullCar
from .results import SIGNAL_UNITS, Results
from .road import Road

__all__ = ["CarBatch", "OuterController", "InnerLoop", "IdealActuator", "PassiveController",
           "simulate", "Observation"]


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


@dataclass(frozen=True)
class Observation:
    """What the outer controller sees at a sample: time, plant state and road under each corner."""

    t: float
    x: np.ndarray  # (N,14)
    road_m: np.ndarray  # (N,4)
    road_vel_mps: np.ndarray  # (N,4)
    force_n: np.ndarray  # (N,4) actual actuator forces at this instant


class OuterController(Protocol):
    """State (and road) -> four desired corner forces (N), batch-wise."""

    name: str

    def __call__(self, obs: Observation, car: CarBatch) -> np.ndarray: ...


class InnerLoop(Protocol):
    """Desired -> actual corner force. States live in the engine's state vector."""

    name: str
    n_states: int

    def initial_state(self, n: int) -> np.ndarray: ...
    def force(self, s: np.ndarray) -> np.ndarray: ...
    def derivative(self, s: np.ndarray, f_desired: np.ndarray, rel_vel: np.ndarray,
                   rel_acc: np.ndarray) -> np.ndarray: ...
    def signals(self, s: np.ndarray, f_desired: np.ndarray, rel_vel: np.ndarray,
                rel_acc: np.ndarray) -> dict[str, np.ndarray]: ...


class PassiveController:
    """No actuator force: the passive car."""

    name = "passive"

    def __call__(self, obs: Observation, car: CarBatch) -> np.ndarray:
        return np.zeros((obs.x.shape[0], 4))


class IdealActuator:
    """The actual force equals the desired force at every instant (no states)."""

    name = "ideal"
    n_states = 0

    def __init__(self, force_limit_n: float = np.inf) -> None:
        self.force_limit_n = force_limit_n

    def initial_state(self, n: int) -> np.ndarray:
        return np.zeros((n, 0))

    def force(self, s: np.ndarray) -> np.ndarray:  # pragma: no cover - not used, desired passes
        raise RuntimeError("IdealActuator has no force state")

    def derivative(self, s, f_desired, rel_vel, rel_acc):
        return np.zeros_like(s)

    def signals(self, s, f_desired, rel_vel, rel_acc):
        return {}


def _check_time(dt: float, duration: float) -> int:
    for name, v in (("dt", dt), ("duration", duration)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or v <= 0:
            raise ParameterError(f"{name} = {v!r}: must be a finite number of seconds > 0")
    if dt > duration:
        raise ParameterError(f"dt = {dt!r}: must not exceed duration = {duration!r}")
    return int(round(duration / dt))


class _RoadSampler:
    """Samples the batch's roads on a time grid, block by block (Python per scenario per block)."""

    def __init__(self, roads: Sequence[Road], car: CarBatch) -> None:
        self.roads = list(roads)
        self.car = car
        self.shared = len(set(map(id, self.roads))) == 1 and car.same_geometry

    def __call__(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.shared:
            d, v = self.roads[0].corner_inputs(t, self.car.wheelbase[0])
            shape = (t.size, self.car.n, 4)
            return np.broadcast_to(d[:, None, :], shape), np.broadcast_to(v[:, None, :], shape)
        out = [r.corner_inputs(t, wb) for r, wb in zip(self.roads, self.car.wheelbase, strict=True)]
        return np.stack([o[0] for o in out], axis=1), np.stack([o[1] for o in out], axis=1)


def simulate(vehicle: VehicleParams | Sequence[VehicleParams],
             road: Road | Sequence[Road],
             controller: OuterController | None = None,
             inner: InnerLoop | None = None,
             *, duration_s: float = 3.0, dt_s: float = 1e-3,
             labels: Sequence[str] | None = None,
             block_steps: int = 500,
             on_block: Callable[[int, int], None] | None = None) -> Results:
    """Simulate a batch of scenarios and return every named signal.

    Parameters
    ----------
    vehicle : VehicleParams or sequence of them
        One set for all scenarios, or one per scenario.
    road : Road or sequence of Road
        One road for all, or one per scenario. The batch size is the longest of the two.
    controller : outer controller; default :class:`PassiveController`.
    inner : inner loop; default :class:`IdealActuator`.
    duration_s, dt_s : simulated time and RK4 step (s).
    """
    n_steps = _check_time(dt_s, duration_s)
    roads = [road] if isinstance(road, Road) else list(road)
    vehicles = [vehicle] if isinstance(vehicle, VehicleParams) else list(vehicle)
    n = max(len(roads), len(vehicles))
    for name, seq in (("road", roads), ("vehicle", vehicles)):
        if len(seq) not in (1, n):
            raise ParameterError(f"{name}: {len(seq)} given for a batch of {n}; give 1 or {n}")
    roads = roads * n if len(roads) == 1 else roads
    car = CarBatch(vehicles, n=n)
    controller = controller or PassiveController()
    inner = inner or IdealActuator()
    sampler = _RoadSampler(roads, car)
    ideal = inner.n_states == 0
    limit = getattr(inner, "force_limit_n", np.inf)

    x = np.zeros((n, 14))
    s = inner.initial_state(n)
    project = getattr(inner, "project", None)  # e.g. keep an adapted parameter in its bounds
    rec: dict[str, np.ndarray] = {}

    def rhs(x: np.ndarray, s: np.ndarray, u_des: np.ndarray, y0: np.ndarray):
        u = np.clip(u_des, -limit, limit) if ideal else inner.force(s)
        f = car.forces(x, u, y0)
        dx = np.concatenate([x[:, 7:14], f["qbdd"], f["zudd"]], axis=1)
        if ideal:
            return dx, s, f, u
        rel_acc = f["ysdd"] - f["zudd"]
        ds = inner.derivative(s, u_des, f["deflection_rate"], rel_acc)
        return dx, ds, f, u

    time = dt_s * np.arange(n_steps + 1)
    u_prev = np.zeros((n, 4))
    for b0 in range(0, n_steps + 1, block_steps):
        b1 = min(b0 + block_steps, n_steps + 1)
        tk = time[b0:b1]
        grid = np.concatenate([tk[:, None], tk[:, None] + 0.5 * dt_s, tk[:, None] + dt_s], axis=1)
        disp, vel = sampler(grid.ravel())
        disp = disp.reshape(b1 - b0, 3, n, 4)
        vel = vel.reshape(b1 - b0, 3, n, 4)
        for j, k in enumerate(range(b0, b1)):
            y0, y0h, y01 = disp[j, 0], disp[j, 1], disp[j, 2]
            force_now = np.clip(u_prev, -limit, limit) if ideal else inner.force(s)
            obs = Observation(float(time[k]), x, y0, vel[j, 0], force_now)
            u_des = np.asarray(controller(obs, car), dtype=float)
            k1x, k1s, f, u = rhs(x, s, u_des, y0)
            _record(rec, k, n_steps + 1, f, u, u_des, y0, x,
                    inner.signals(s, u_des, f["deflection_rate"], f["ysdd"] - f["zudd"]))
            if k == n_steps:
                break
            h = dt_s
            k2x, k2s, _, _ = rhs(x + 0.5 * h * k1x, s + 0.5 * h * k1s, u_des, y0h)
            k3x, k3s, _, _ = rhs(x + 0.5 * h * k2x, s + 0.5 * h * k2s, u_des, y0h)
            k4x, k4s, _, _ = rhs(x + h * k3x, s + h * k3s, u_des, y01)
            x = x + (h / 6.0) * (k1x + 2 * k2x + 2 * k3x + k4x)
            s = s + (h / 6.0) * (k1s + 2 * k2s + 2 * k3s + k4s)
            if project is not None:
                s = project(s)
            u_prev = u_des
        if on_block is not None:
            on_block(b1, n_steps + 1)
    labels = list(labels) if labels is not None else [f"scenario{i}" for i in range(n)]
    return Results(time, rec, {k: SIGNAL_UNITS[k] for k in rec}, labels,
                   meta={"controller": getattr(controller, "name", type(controller).__name__),
                         "inner": inner.name, "dt_s": dt_s, "duration_s": duration_s,
                         "rattle_limit_m": car.limit[:, 0].tolist(),
                         "static_tyre_load_n": car.static_tyre.tolist()})


def _record(rec: dict[str, np.ndarray], k: int, total: int, f: dict, u: np.ndarray, u_des: np.ndarray,
            y0: np.ndarray, x: np.ndarray, extra: dict[str, np.ndarray]) -> None:
    values = {
        "body_accel": f["ysdd"], "deflection": f["deflection"], "deflection_rate": f["deflection_rate"],
        "tyre_deflection": x[:, 3:7] - y0, "road": y0, "force": u, "force_desired": u_des,
        "tyre_load": f["tyre_load"], "bumpstop_force": f["bumpstop_force"],
        "wheel_accel": f["zudd"],
        "heave_accel": f["qbdd"][:, 0], "pitch_accel": f["qbdd"][:, 1], "roll_accel": f["qbdd"][:, 2],
        "heave": x[:, 0], "pitch": x[:, 1], "roll": x[:, 2],
        **extra,
    }
    if k == 0:
        for name, v in values.items():
            rec[name] = np.empty((total,) + np.shape(v))
    for name, v in values.items():
        rec[name][k] = v

