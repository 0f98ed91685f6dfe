"""numba kernels of :mod:`suspension.simulation.fastpath`, at module level so numba can cache them on disk
(a kernel defined in a closure is compiled again in every process). Importing this module needs
numba."""

import numba as nb
import numpy as np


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

@nb.njit(cache=True, inline="always")
def _axpy(dst, base, h, k):
    for i in range(base.shape[0]):
        dst[i] = base[i] + h * k[i]


@nb.njit(cache=True, inline="always")
def _sos_step(sos, z, x):
    y = x
    for q in range(sos.shape[0]):
        b0, b1, b2, a1, a2 = sos[q, 0], sos[q, 1], sos[q, 2], sos[q, 4], sos[q, 5]
        yq = b0 * y + z[q, 0]
        z[q, 0] = b1 * y - a1 * yq + z[q, 1]
        z[q, 1] = b2 * y - a2 * yq
        y = yq
    return y

@nb.njit(cache=True, inline="always")
def _accumulate(b, out, xb, y0, k1x, static, lim, dt, sos, cm, bm, wkz, prev_on, first):
    # per corner: 0/1 body accel sumsq/peak, 2/3 deflection, 4/5 tyre deflection, 6/7 force,
    # 8 dynamic tyre load sumsq, 9 samples off the ground, 10 contacts, 11 energy, 12/13 Wk sum a^2, a^4
    for i in range(4):
        a = out[5, i]
        d = out[0, i]
        td = xb[3 + i] - y0[i]
        f = out[3, i]
        load = out[2, i] + static[i]
        vals = (a, d, td, f)
        for q in range(4):
            v = vals[q]
            cm[b, i, 2 * q] += v * v
            if abs(v) > cm[b, i, 2 * q + 1]:
                cm[b, i, 2 * q + 1] = abs(v)
        cm[b, i, 8] += (load - static[i]) ** 2
        if load <= 0:
            cm[b, i, 9] += 1
        on = abs(d) > lim
        if on and (first or not prev_on[b, i]):
            cm[b, i, 10] += 1
        prev_on[b, i] = on
        cm[b, i, 11] += abs(f * out[1, i]) * dt
        aw = _sos_step(sos, wkz[b, i], a)
        cm[b, i, 12] += aw * aw
        cm[b, i, 13] += aw ** 4
    for k in range(3):
        v = k1x[7 + k]
        bm[b, 2 * k] += v * v
        if abs(v) > bm[b, 2 * k + 1]:
            bm[b, 2 * k + 1] = abs(v)
    aw = _sos_step(sos, wkz[b, 4], k1x[7])
    bm[b, 6] += aw * aw
    bm[b, 7] += aw ** 4

@nb.njit(parallel=True, cache=True)
def run_block(x, s, k0, nsteps, total, dt, disp, T, ib, imu, ks, cs, kt, lim, kbs, cbs, floor, act, law,
              gains, rules, mlow, mhigh, mcos, road_in_state, fmax, static, rec, record,
              sos, cm, bm, wkz, prev_on, do_metrics, bounds, fail, bad):
    # bounds: |deflection|, |tyre deflection| (m), |pitch|, |roll| (rad), |any rate|; fail[b]: the
    # first bad sample of scenario b (-1: ok), bad[b]: that state and the road under it
    n = x.shape[0]
    nr = gains.shape[0]
    nd = gains.shape[2]
    for b in nb.prange(n):
        if fail[b] >= 0:  # stopped: its state stays frozen at the last good step
            continue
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
            if do_metrics:
                _accumulate(b, out, xb, y0, k1x, static[b], lim[b], dt, sos, cm, bm, wkz, prev_on, k0 + j == 0)
            if k0 + j == total - 1:  # the last sample is recorded, not integrated past
                break
            h2 = 0.5 * dt
            _axpy(xt, xb, h2, k1x)
            _axpy(st, sb, h2, k1s)
            rhs(xt, st, u, disp[j, 1, b], T[b], ib[b], imu[b], ks[b], cs[b], kt[b], lim[b], kbs[b], cbs[b],
                floor[b], act, law, k2x, k2s, out)
            _axpy(xt, xb, h2, k2x)
            _axpy(st, sb, h2, k2s)
            rhs(xt, st, u, disp[j, 1, b], T[b], ib[b], imu[b], ks[b], cs[b], kt[b], lim[b], kbs[b], cbs[b],
                floor[b], act, law, k3x, k3s, out)
            _axpy(xt, xb, dt, k3x)
            _axpy(st, sb, dt, k3s)
            rhs(xt, st, u, disp[j, 2, b], T[b], ib[b], imu[b], ks[b], cs[b], kt[b], lim[b], kbs[b], cbs[b],
                floor[b], act, law, k4x, k4s, out)
            for k in range(14):
                xt[k] = xb[k] + (dt / 6.0) * (k1x[k] + 2 * k2x[k] + 2 * k3x[k] + k4x[k])
            for k in range(16):
                st[k] = sb[k] + (dt / 6.0) * (k1s[k] + 2 * k2s[k] + 2 * k3s[k] + k4s[k])
            # divergence: ``<=`` is False for NaN, so each test also catches non-finite values
            ok = True
            y1 = disp[j, 2, b]
            for i in range(4):
                ys = T[b, i, 0] * xt[0] + T[b, i, 1] * xt[1] + T[b, i, 2] * xt[2]
                if not (abs(ys - xt[3 + i]) <= bounds[0] and abs(xt[3 + i] - y1[i]) <= bounds[1]):
                    ok = False
            for k in range(1, 3):
                if not abs(xt[k]) <= bounds[2]:
                    ok = False
            for k in range(7, 14):
                if not abs(xt[k]) <= bounds[3]:
                    ok = False
            for k in range(16):
                if not np.isfinite(st[k]):
                    ok = False
            if not ok:  # stop here: keep the last good state, note the bad one
                fail[b] = k0 + j + 1
                for k in range(14):
                    bad[b, k] = xt[k]
                for k in range(16):
                    bad[b, 14 + k] = st[k]
                for i in range(4):
                    bad[b, 30 + i] = y1[i]
                break
            xb, xt = xt, xb  # the new state becomes current; the old buffer is the next scratch
            sb, st = st, sb
            act_rmin, act_rmax = act[16], act[17]
            for i in range(4):
                sb[12 + i] = min(max(sb[12 + i], act_rmin), act_rmax)
                sb[i] = min(max(sb[i], -act[10]), act[10])
        x[b] = xb
        s[b] = sb

