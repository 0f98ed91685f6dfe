"""A compiled (numba) path for the full closed loop: PDC outer controller, four hydraulic
actuators under ARC or backstepping, bump stops and tyre lift-off, RK4, parallel over scenarios.

It computes exactly what :func:`suspension.engine.simulate` computes for that combination (a test
holds them within 1e-9 relative); :func:`simulate` there stays the general, readable reference.
numba is an optional dependency, imported lazily: without it, :func:`available` is False and
callers use the numpy engine.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .actuator import HydraulicInnerLoop
from .engine import CarBatch, _check_time, _RoadSampler
from .fuzzy import PDCController
from .params import CORNERS, ParameterError, VehicleParams
from .results import SIGNAL_UNITS, Results
from .road import Road

__all__ = ["available", "simulate_fast", "RECORDED"]

RECORDED = ("body_accel", "deflection", "tyre_deflection", "road", "force", "force_desired", "tyre_load",
            "heave_accel", "pitch_accel", "roll_accel")
_KERNELS: dict = {}


def available() -> bool:
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def _kernels():
    if _KERNELS:
        return _KERNELS
    import numba as nb

    @nb.njit(cache=True, fastmath=False, inline="always")
    def rhs(x, s, u_des, y0, T, ib, imu, ks, cs, kt, lim, kbs, cbs, floor, act, law, dx, ds, out):
        # act: q1, q2, theta, theta_nom, theta_min, theta_max, kf, Ps, A, xmax, fcap, wc, c1, eta, eps1, fref,
        #      rmin, rmax, robust gain cap
        q1, q2, th, thn, thm, thM, kf, ps, area, xmax, fcap, wc, c1, eta, eps1, fref, rmin, rmax, kmax = act
        ysd = np.empty(4)
        fb = np.zeros(3)
        for i in range(4):
            ys = T[i, 0] * x[0] + T[i, 1] * x[1] + T[i, 2] * x[2]
            ysd[i] = T[i, 0] * x[7] + T[i, 1] * x[8] + T[i, 2] * x[9]
            d = ys - x[3 + i]
            dd = ysd[i] - x[10 + i]
            over = abs(d) - lim
            fbs = 0.0
            if over > 0:
                fbs = -kbs * np.sign(d) * over - cbs * dd
            u = min(max(s[i], -fcap), fcap)
            fc = -ks[i] * d - cs[i] * dd + u + fbs
            ft = max(kt[i] * (y0[i] - x[3 + i]), floor[i])
            out[0, i] = d
            out[1, i] = dd
            out[2, i] = ft
            out[3, i] = u
            out[4, i] = fc
            fb[0] += T[i, 0] * fc
            fb[1] += T[i, 1] * fc
            fb[2] += T[i, 2] * fc
        for k in range(3):
            dx[7 + k] = fb[k] * ib[k]
        for k in range(7):
            dx[k] = x[7 + k]
        for i in range(4):
            zudd = (out[2, i] - out[4, i]) * imu[i]
            dx[10 + i] = zudd
            ysdd = T[i, 0] * dx[7] + T[i, 1] * dx[8] + T[i, 2] * dx[9]
            out[5, i] = ysdd
            rel_acc = ysdd - zudd
            v = out[1, i]
            fa, fcmd, fcd = s[i], s[4 + i], s[8 + i]
            z = fa - fcmd
            r = min(max(s[12 + i], rmin), rmax) if law == 0 else 1.0
            thh = r * thn
            phi = (fcd - c1 * z - kf * rel_acc) / thh
            g = (phi + q1 * v) / q2
            if law == 0:
                k_s = thM * (thM - thm) ** 2 * phi ** 2 / (4 * eps1 * thm)
                g += -z * min(k_s, kmax) / (thM * q2)
            head = ps - np.sign(g) * fa / area
            xs = g / np.sqrt(max(head, 1e-3 * ps))
            xs = min(max(xs, -xmax), xmax)
            head2 = max(ps - np.sign(xs) * fa / area, 0.0)
            fad = th * (-q1 * v + q2 * xs * np.sqrt(head2)) + kf * rel_acc
            if (fa >= fcap and fad > 0) or (fa <= -fcap and fad < 0):
                fad = 0.0
            ds[i] = fad
            ds[4 + i] = fcd
            ds[8 + i] = wc * wc * (u_des[i] - fcmd) - np.sqrt(2.0) * wc * fcd
            if law == 0:
                rate = eta * (z / fref) * (thn * phi / fref)
                if (r >= rmax and rate > 0) or (r <= rmin and rate < 0):
                    rate = 0.0
                ds[12 + i] = rate
            else:
                ds[12 + i] = 0.0

    @nb.njit(parallel=True, cache=True)
    def run_block(x, s, k0, nsteps, total, dt, disp, T, ib, imu, ks, cs, kt, lim, kbs, cbs, floor, act, law,
                  gains, rules, mlow, mhigh, mcos, road_in_state, fmax, static, rec, record):
        n = x.shape[0]
        nr = gains.shape[0]
        nd = gains.shape[2]
        for b in nb.prange(n):
            xb = x[b].copy()
            sb = s[b].copy()
            xd = np.empty(nd)
            u = np.empty(4)
            k1x = np.empty(14)
            k2x = np.empty(14)
            k3x = np.empty(14)
            k4x = np.empty(14)
            k1s = np.empty(16)
            k2s = np.empty(16)
            k3s = np.empty(16)
            k4s = np.empty(16)
            xt = np.empty(14)
            st = np.empty(16)
            out = np.empty((6, 4))
            m1 = np.empty(4)
            for j in range(nsteps):
                y0 = disp[j, 0, b]
                # ---- outer controller (zero-order hold): PDC over the design state
                for k in range(14):
                    xd[k] = xb[k]
                if road_in_state:
                    for k in range(4):
                        xd[14 + k] = y0[k]
                for i in range(4):
                    ys = T[b, i, 0] * xb[0] + T[b, i, 1] * xb[1] + T[b, i, 2] * xb[2]
                    h = abs(ys - xb[3 + i])
                    sc = min(max((h - mlow) / (mhigh - mlow), 0.0), 1.0)
                    m1[i] = 0.5 * (1.0 + np.cos(np.pi * sc)) if mcos else 1.0 - sc
                for c in range(4):
                    u[c] = 0.0
                for rr in range(nr):
                    w = 1.0
                    if nr > 1:
                        for i in range(4):
                            w *= rules[rr, i] * m1[i] + (1.0 - rules[rr, i]) * (1.0 - m1[i])
                    for c in range(4):
                        acc = 0.0
                        for k in range(nd):
                            acc += gains[rr, c, k] * xd[k]
                        u[c] += w * acc
                for c in range(4):
                    u[c] = min(max(u[c], -fmax), fmax)
                # ---- RK4
                rhs(xb, sb, u, y0, T[b], ib[b], imu[b], ks[b], cs[b], kt[b], lim[b], kbs[b], cbs[b], floor[b],
                    act, law, k1x, k1s, out)
                if record:
                    kk = k0 + j
                    for i in range(4):
                        rec[kk, b, 0, i] = out[5, i]
                        rec[kk, b, 1, i] = out[0, i]
                        rec[kk, b, 2, i] = xb[3 + i] - y0[i]
                        rec[kk, b, 3, i] = y0[i]
                        rec[kk, b, 4, i] = out[3, i]
                        rec[kk, b, 5, i] = u[i]
                        rec[kk, b, 6, i] = out[2, i] + static[b, i]
                    rec[kk, b, 7, 0] = k1x[7]
                    rec[kk, b, 7, 1] = k1x[8]
                    rec[kk, b, 7, 2] = k1x[9]
                if k0 + j == total - 1:  # the last sample is recorded, not integrated past
                    break
                h2 = 0.5 * dt
                for k in range(14):
                    xt[k] = xb[k] + h2 * k1x[k]
                for k in range(16):
                    st[k] = sb[k] + h2 * k1s[k]
                rhs(xt, st, u, disp[j, 1, b], T[b], ib[b], imu[b], ks[b], cs[b], kt[b], lim[b], kbs[b], cbs[b],
                    floor[b], act, law, k2x, k2s, out)
                for k in range(14):
                    xt[k] = xb[k] + h2 * k2x[k]
                for k in range(16):
                    st[k] = sb[k] + h2 * k2s[k]
                rhs(xt, st, u, disp[j, 1, b], T[b], ib[b], imu[b], ks[b], cs[b], kt[b], lim[b], kbs[b], cbs[b],
                    floor[b], act, law, k3x, k3s, out)
                for k in range(14):
                    xt[k] = xb[k] + dt * k3x[k]
                for k in range(16):
                    st[k] = sb[k] + dt * k3s[k]
                rhs(xt, st, u, disp[j, 2, b], T[b], ib[b], imu[b], ks[b], cs[b], kt[b], lim[b], kbs[b], cbs[b],
                    floor[b], act, law, k4x, k4s, out)
                for k in range(14):
                    xb[k] = xb[k] + (dt / 6.0) * (k1x[k] + 2 * k2x[k] + 2 * k3x[k] + k4x[k])
                for k in range(16):
                    sb[k] = sb[k] + (dt / 6.0) * (k1s[k] + 2 * k2s[k] + 2 * k3s[k] + k4s[k])
                act_rmin, act_rmax = act[16], act[17]
                for i in range(4):
                    sb[12 + i] = min(max(sb[12 + i], act_rmin), act_rmax)
                    sb[i] = min(max(sb[i], -act[10]), act[10])
            x[b] = xb
            s[b] = sb

    _KERNELS.update(run_block=run_block)
    return _KERNELS


def simulate_fast(vehicle: VehicleParams | Sequence[VehicleParams], road: Road | Sequence[Road],
                  controller: PDCController, inner: HydraulicInnerLoop, *, duration_s: float = 3.0,
                  dt_s: float = 1e-3, block_steps: int = 50, record: bool = True,
                  labels: Sequence[str] | None = None) -> Results | dict[str, np.ndarray]:
    """The closed loop of ``controller`` and ``inner`` on a batch, compiled.

    Returns :class:`Results` with the signals in :data:`RECORDED` when ``record``; otherwise the
    final plant and actuator states only (memory independent of the number of steps).
    """
    if not available():
        raise ParameterError("the compiled path needs numba (pip install numba); use engine.simulate")
    if not isinstance(controller, PDCController) or not isinstance(inner, HydraulicInnerLoop):
        raise ParameterError("the compiled path covers a PDC/LQR/H-inf outer loop with a hydraulic inner loop")
    if inner.lag:
        raise ParameterError("the compiled path has no valve lag; use engine.simulate")
    n_steps = _check_time(dt_s, duration_s)
    roads = [road] if isinstance(road, Road) else list(road)
    vehicles = [vehicle] if isinstance(vehicle, VehicleParams) else list(vehicle)
    n = max(len(roads), len(vehicles))
    roads = roads * n if len(roads) == 1 else roads
    car = CarBatch(vehicles, n=n)
    sampler = _RoadSampler(roads, car)
    kern = _kernels()["run_block"]
    p, g = inner.p, inner.g
    act = np.array([p.q1_m4, p.q2, p.theta, p.theta_nominal, p.theta_min, p.theta_max, p.kf, p.supply_pressure_pa,
                    p.piston_area_m2, p.spool_limit_m, inner.force_limit_n, inner._wc, g.c1, g.eta, g.epsilon1,
                    g.force_ref_n, inner._r_min, inner._r_max, g.robust_gain_max_per_s])
    law = 0 if inner.law == "arc" else 1
    mem = controller.membership
    mlow, mhigh, mcos = (mem.low_m, mem.high_m, mem.shape == "cosine") if mem else (0.0, 1.0, True)
    gains = np.ascontiguousarray(controller.gains)
    rules = np.ascontiguousarray(controller.rules, dtype=float)
    x = np.zeros((n, 14))
    s = inner.initial_state(n)
    total = n_steps + 1
    rec = np.empty((total, n, 8, 4)) if record else np.empty((1, 1, 8, 4))
    time = dt_s * np.arange(total)
    lim = np.ascontiguousarray(car.limit[:, 0])
    kbs = np.ascontiguousarray(car.k_bs[:, 0])
    cbs = np.ascontiguousarray(car.c_bs[:, 0])
    floor = np.ascontiguousarray(np.maximum(car.tyre_floor, -1e300))
    for b0 in range(0, total, block_steps):
        b1 = min(b0 + block_steps, total)
        tk = time[b0:b1]
        grid = np.concatenate([tk[:, None], tk[:, None] + 0.5 * dt_s, tk[:, None] + dt_s], axis=1)
        disp, _ = sampler(grid.ravel())
        disp = np.array(disp.reshape(b1 - b0, 3, n, 4), order="C")  # writable: one compiled signature
        kern(x, s, b0, b1 - b0, total, dt_s, disp, car.T, car.inv_body, car.inv_mu,
             car.k_s, car.c_s, car.k_t, lim, kbs, cbs, floor, act, law, gains, rules, mlow, mhigh, mcos,
             gains.shape[2] == 18, controller.force_limit_n, car.static_tyre, rec, record)
    if not record:
        return {"x": x, "s": s}
    names = RECORDED
    sig = {names[k]: rec[:, :, k, :].copy() for k in range(7)}
    sig["heave_accel"] = rec[:, :, 7, 0].copy()
    sig["pitch_accel"] = rec[:, :, 7, 1].copy()
    sig["roll_accel"] = rec[:, :, 7, 2].copy()
    labels = list(labels) if labels is not None else [f"scenario{i}" for i in range(n)]
    return Results(time, sig, {k: SIGNAL_UNITS[k] for k in sig}, labels,
                   meta={"controller": controller.name, "inner": inner.name, "dt_s": dt_s, "duration_s": duration_s,
                         "rattle_limit_m": car.limit[:, 0].tolist(), "static_tyre_load_n": car.static_tyre.tolist(),
                         "engine": "numba", "corners": list(CORNERS)})
