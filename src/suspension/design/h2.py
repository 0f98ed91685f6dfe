"""The comfort and clearance gains by structured H2 synthesis on the ISO 8608 roads themselves.

The gain ``u = K x`` (4 x 14) is a static state feedback on the car's 14 states; it does not feed
back the road height under the tyres (a real car does not measure it, and a gain on it turns every
step of the road, a pothole's edge or a kerb, into a step of force). Its cost and constraints are
the car's response to an ISO 8608 road at each design speed, computed exactly in the frequency
domain: each track (left, right) a random profile of displacement PSD ``Gd(n0) (n/n0)^-2`` over
``n_min``-``n_max`` cycle/m, the rear wheels on the front wheels' road a wheelbase later
(``exp(-j w (a + b) / V)``), the two tracks independent. Every RMS is relative to the passive car's
on the same road at the same speed, so the road's class cancels and one rule serves any car:

    var_g,c(V) = sum_tracks int |h_g,c(jw)|^2 Gd(w) dw,   h = (C_g + D_g K) (jw I - A - B K)^-1 B_w v + D_y v,

with the ISO 2631-1 Wk weighting (:mod:`suspension.model.comfort`) on the body acceleration.
:func:`comfort_gain` minimizes the mean over the speeds of Wk-weighted plus ``accel_weight`` x
unweighted corner acceleration (each over passive) plus ``force_weight`` x (force / limit)^2, with
every corner's RMS dynamic tyre load and RMS travel at every speed at most ``tyre_load_ratio`` and
``travel_ratio`` times the passive car's; by Newton steps on the exact cost, gradient and Hessian
(the gradient of ``|h|^2`` in ``K`` is ``2 Re(conj(h) (D + C_K M^-1 B)' (M^-1 B_w v)')``,
``M = jw I - A - B K``; the Hessian :meth:`RoadSpectrumModel.cost_grad_hess`), damped in a trust
region, then quasi-Newton descent where they stall (from Newton's last Hessian), the bounds by an
exterior penalty, from the passive car (``K = 0``, always stable). The cost and gradient solve every
speed at once by one eigendecomposition of the loop where it is well-conditioned.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from scipy import optimize

from suspension.exceptions import DesignError
from suspension.model.comfort import wk_polynomials
from suspension.model.params import VehicleParams
from suspension.model.plant import FullCar

__all__ = ["RoadSpectrumModel", "road_spectrum_model", "comfort_gain",
           "GROUPS", "DESIGN_SPEEDS_MPS", "damping_ratios", "slowest_decay_per_s", "MIN_DECAY_FRACTION",
           "CLEARANCE_SPEEDS_MPS"]

#: Every pole of a designed loop decays at least this fraction of the passive car's slowest mode's
#: rate: no motion of the active car settles more than twice as slowly as the passive car's (a
#: comfort cost alone would cancel a spring and let the body float, a pole at the origin).
MIN_DECAY_FRACTION = 0.5

#: The output groups, each per corner: ISO 2631-1 Wk-weighted and unweighted body acceleration,
#: dynamic tyre load over static, suspension travel, actuator force.
GROUPS = ("wk", "accel", "tyre", "travel", "force")
#: The speeds the default design is made for: the assessment battery's random roads.
#: The design speeds (m/s): town (5: a slow, long bump is a low-frequency input, where a comfort gain
#: alone lets the body float and spends the stroke: without it, 7 cm at 5 m/s hit the stops where
#: the passive car stays at 0.58 of the stroke), urban, rural, motorway.
DESIGN_SPEEDS_MPS = (5.0, 10.0, 20.0, 30.0)
#: The clearance gain's design speeds (m/s): the open road, where a stop is approached at speed.
CLEARANCE_SPEEDS_MPS = (10.0, 20.0, 30.0)
#: Each descent of :func:`comfort_gain` starts with up to this many Newton steps on the exact Hessian;
#: where they stall (a pole on the disk's edge, a bound's penalty switching on and off) quasi-Newton
#: descent goes on from there (benchmarks/design_family.py: the CPU against quasi-Newton alone).
NEWTON_ITERATIONS = 200
N_PLANT = 14
#: The modal solves (:meth:`RoadSpectrumModel.cost_grad_variances`) are used while the loop's eigenvector
#: matrix has ``|V| |V^-1|`` (Frobenius) below this, their error ~ this x eps (2e-10); else batched inverses.
MODAL_MAX_CONDITION = 1e6


@dataclass(frozen=True, eq=False)
class RoadSpectrumModel:
    """The car on ISO 8608 roads at ``speeds_mps``, sampled in frequency, its forces through the
    inner loop's lag ``F_a = F_d / (1 + s / lag_radps)``.

    Attributes
    ----------
    vehicle : VehicleParams
    speeds_mps : tuple of float
    A, B, B_w : ndarray
        The minimal realization (:attr:`FullCar.minimal`): 14 states, forces, road displacement.
    rows : dict
        Per group ``(C, D, D_y)``: ``y = C x + D F_a + D_y y0`` (4 rows each).
    grid : list of dict
        Per speed: ``w`` (rad/s), ``g`` (the road PSD times the quadrature weight), ``V`` (F, 4, 2:
        the road's input vector of each track), ``Y`` (``B_w V``), ``wk`` (the Wk weighting at
        ``w``), ``lag`` (the inner loop's response at ``w``).
    passive : ndarray (S, groups, 4)
        The passive car's variance of each group per speed; the force's is 1 (weighed against the
        force scale).
    force_scale_n : float
    lag_radps : float or None
        The inner loop's bandwidth (None: an ideal actuator).
    """

    vehicle: VehicleParams
    speeds_mps: tuple[float, ...]
    A: np.ndarray
    B: np.ndarray
    B_w: np.ndarray
    rows: dict
    grid: list
    passive: np.ndarray
    force_scale_n: float
    lag_radps: float | None = None

    def stable(self, K: np.ndarray) -> bool:
        """Whether ``u = K x`` through the lag stabilizes the car.

        Parameters
        ----------
        K : ndarray (4, 14)

        Returns
        -------
        bool
        """
        return _stable(self._loop(K))

    def _loop(self, K: np.ndarray) -> np.ndarray:
        """The closed loop's state matrix: ``A + B K`` (ideal actuator), or with the lag's four states
        ``[[A, B], [a K, -a I]]`` (``F_a' = a (K x - F_a)``)."""
        if self.lag_radps is None:
            return self.A + self.B @ K
        a = self.lag_radps
        return np.block([[self.A, self.B], [a * K, -a * np.eye(4)]])

    def _modes(self, K: np.ndarray, modal: bool = True) -> tuple | None:
        """The closed loop's modal form for every speed's solves, or None when it is not stable.

        ``(jw I - Acl)^-1 = V diag(1 / (jw - lambda)) V^-1``: with the lag as states of the loop its
        resolvent carries ``l(w)`` itself, so one eigendecomposition serves every frequency and speed
        (``X`` and ``l M^-1 B`` are the car's rows of the loop's response to the road and to a force
        command at the lag's input). ``(lam, Vc, Wy, Wu)``: the eigenvalues, the car's rows of ``V``,
        the rows of ``V^-1`` the road enters by (n, 14) and ``V^-1`` times the command's input (n, 4);
        ``Vc`` None where ``V`` is ill-conditioned (poles merging; ``modal`` False): the solves are then
        batched inverses of ``M = jw I - A - l B K``."""
        Acl = self._loop(K)
        if not modal:
            return (np.linalg.eigvals(Acl), None, None, None) if _stable(Acl) else None
        lam, V = np.linalg.eig(Acl)
        if not lam.real.max() < 0:
            return None
        try:
            W = np.linalg.inv(V)
        except np.linalg.LinAlgError:
            return lam, None, None, None
        # relative error of the modal sums ~ cond(V) eps: past 1e6 the inverse is the accurate way
        if np.linalg.norm(V) * np.linalg.norm(W) > MODAL_MAX_CONDITION:
            return lam, None, None, None
        if self.lag_radps is None:
            return lam, V, W, W @ self.B
        return lam, V[:N_PLANT], W[:, :N_PLANT], self.lag_radps * W[:, N_PLANT:]

    def _solve(self, K: np.ndarray, s: int, modes: tuple | None = None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``Z = l M^-1 B`` (F, 14, 4), the state response ``X = M^-1 Y`` (F, 14, 2) and the lag ``l`` (F,)
        at speed ``s``, ``M = jw I - A - l B K``: from the modal form ``modes`` (:meth:`_modes`), or by
        batched inverses where it has none."""
        g = self.grid[s]
        if modes is not None and modes[1] is not None:
            lam, Vc, Wy, Wu = modes
            T = Vc[None] / (1j * g["w"][:, None, None] - lam[None, None, :])  # V diag(1 / (jw - lambda)), (F, 14, n)
            return T @ Wu, T @ (Wy @ g["Y"]), g["lag"]
        BK = g["lag"][:, None, None] * (self.B @ K)[None]
        Minv = np.linalg.inv(1j * g["w"][:, None, None] * np.eye(N_PLANT) - self.A[None] - BK)
        return g["lag"][:, None, None] * (Minv @ self.B), Minv @ g["Y"], g["lag"]

    def responses(self, K: np.ndarray, s: int) -> np.ndarray:
        """Each group's frequency response at speed ``s``: (F, groups x 4, 2 tracks).

        Parameters
        ----------
        K : ndarray (4, 14)
        s : int
            The speed's index.

        Returns
        -------
        ndarray
        """
        g = self.grid[s]
        _, X, lag = self._solve(K, s, self._modes(K))
        out = []
        for name in GROUPS:
            C, D, Dy = self.rows[name]
            h = C @ X + lag[:, None, None] * ((D @ K) @ X) + Dy @ g["V"]
            if name == "wk":
                h = g["wk"][:, None, None] * h
            out.append(h)
        return np.concatenate(out, axis=1)

    def variances(self, K: np.ndarray) -> np.ndarray | None:
        """The variance of every group per speed and corner, (S, groups, 4); None if unstable.

        Parameters
        ----------
        K : ndarray (4, 14)

        Returns
        -------
        ndarray or None
        """
        if not self.stable(K):
            return None
        out = np.empty((len(self.speeds_mps), len(GROUPS), 4))
        for s, g in enumerate(self.grid):
            h = self.responses(K, s)
            v = np.sum((h.real ** 2 + h.imag ** 2) * g["g"][:, None, None], axis=(0, 2))
            out[s] = v.reshape(len(GROUPS), 4)
        return out

    def ratios(self, K: np.ndarray) -> dict[str, np.ndarray] | None:
        """RMS of each group over the passive car's, per speed and corner (S, 4); the force's over
        the force scale; None if unstable.

        Parameters
        ----------
        K : ndarray (4, 14)

        Returns
        -------
        dict or None

        Examples
        --------
        >>> m = road_spectrum_model(VehicleParams(), 13350.0)
        >>> r = m.ratios(np.zeros((4, 14)))
        >>> float(r["wk"].max()), float(r["tyre"].min())
        (1.0, 1.0)
        """
        v = self.variances(K)
        if v is None:
            return None
        return {name: np.sqrt(v[:, k] / self.passive[:, k]) for k, name in enumerate(GROUPS)}

    def cost_grad(self, K: np.ndarray, weights) -> tuple[float, np.ndarray | None]:
        """``J = sum_s,g,c weights[s, g, c] var[s, g, c] / passive[s, g, c]`` and dJ/dK (4, 14).

        With ``h = (C + l D K) X + D_y v`` and ``X = M^-1 Y``, ``M = jw I - A - l B K`` (``l`` the
        lag), ``dh/dK_ij = l (D + (C + l D K) M^-1 B)_i X_j``.

        Parameters
        ----------
        K : ndarray (4, 14)
        weights : ndarray (S, groups, 4), or callable
            A callable is given ``(s, var_s)`` (that speed's variances, (groups, 4)) and returns that
            speed's weights: the gradient of a penalty on the variances, in the same pass.

        Returns
        -------
        (float, ndarray or None)
            ``(inf, None)`` when the loop is not stable.
        """
        out = self.cost_grad_variances(K, weights)
        return (np.inf, None) if out is None else out[:2]

    def _outputs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The stacked output rows of every group (C, D, the road's Dy) and which rows are Wk-weighted."""
        C = np.vstack([self.rows[n][0] for n in GROUPS])
        D = np.vstack([self.rows[n][1] for n in GROUPS])
        Dy = np.vstack([self.rows[n][2] for n in GROUPS])
        return C, D, Dy, np.repeat(np.array(GROUPS) == "wk", 4)

    def _response(self, K: np.ndarray, s: int, g: dict, C: np.ndarray, D: np.ndarray, Dy: np.ndarray,
                  is_wk: np.ndarray, modes: tuple | None) -> tuple[np.ndarray, ...]:
        """The closed loop's output response at speed ``s`` over its frequency grid ``g``: the solve
        (Z = l M^-1 B, X, lag), the Wk weights fw (F, R), C_K (F, R, 14), h (F, R, 2) and |h|^2."""
        Z, X, lag = self._solve(K, s, modes)
        fw = np.where(is_wk[None, :], g["wk"][:, None], 1.0)  # (F, R)
        Ck = C[None] + lag[:, None, None] * (D @ K)[None]  # (F, R, 14)
        h = fw[:, :, None] * (Ck @ X + Dy @ g["V"])  # (F, R, 2)
        return Z, X, lag, fw, Ck, h, h.real ** 2 + h.imag ** 2

    def cost_grad_variances(self, K: np.ndarray, weights, modal: bool = True
                            ) -> tuple[float, np.ndarray, np.ndarray] | None:
        """:meth:`cost_grad` and the variances (S, groups, 4) from one solve per frequency; None when
        the loop is not stable.

        Parameters
        ----------
        K : ndarray (4, 14)
        weights : ndarray (S, groups, 4), or callable (see :meth:`cost_grad`)
        modal : bool
            Solve by the loop's eigendecomposition where it is well-conditioned (the default), else
            (False, or where it is not) by batched inverses: the same numbers to rounding.

        Returns
        -------
        (float, ndarray, ndarray) or None
        """
        modes = self._modes(K, modal)
        if modes is None:
            return None
        # every speed at once, the products batched per speed (small enough that BLAS runs them on one
        # thread: the same numbers on any machine, and no threads spinning on a busy one)
        st = self._stacked
        S, F = st["w"].shape
        C, D, Dy, is_wk = self._outputs()
        R = len(C)
        X2, Z3 = self._solve_stacked(K, modes)  # (S, 14, F x 2), (S, 14, F x 4)
        lag = st["lag"][:, None, :, None]
        DK = D @ K
        CX = _real_times(np.vstack([C, DK]), X2).reshape(S, 2 * R, F, 2)  # C_K = C + l D K
        h = st["fw"][..., None] * (CX[:, :R] + lag * CX[:, R:] + st["DyV"])  # (S, R, F, 2)
        p = h.real ** 2 + h.imag ** 2
        pg = np.sum(p, axis=3) * st["g"][:, None, :]  # (S, R, F)
        var = np.sum(pg, axis=2).reshape(S, len(GROUPS), 4)
        w = np.empty((S, R))
        for s in range(S):
            w_s = weights(s, var[s]) if callable(weights) else weights[s]
            w[s] = (np.asarray(w_s) / self.passive[s]).reshape(-1)
        J = float(np.sum(w * var.reshape(S, R)))
        keep = np.any(w != 0, axis=0)
        nk = int(keep.sum())
        if not nk:
            return J, np.zeros((4, N_PLANT)), var
        a2 = w[:, keep, None] * st["g"][:, None, :]  # (S, R', F)
        CZ = _real_times(np.vstack([C[keep], DK[keep]]), Z3).reshape(S, 2 * nk, F, 4)
        row = lag * (D[keep][None, :, None, :] + CZ[:, nk:]) + CZ[:, :nk]  # l (D + C_K M^-1 B), (S, R', F, 4)
        coef = 2 * (a2 * st["fw"][:, keep])[..., None] * np.conj(h[:, keep])  # (S, R', F, 2)
        P = np.einsum("srfi,srft->sift", row, coef).reshape(S, 4, F * 2)
        return J, np.sum(P @ np.transpose(X2, (0, 2, 1)), axis=0).real, var

    @cached_property
    def _stacked(self) -> dict:
        """Every speed's grid as one array each (S speeds x F frequencies): ``w``, ``g``, ``lag`` (S, F),
        the Wk weights ``fw`` (S, R, F), the road's input ``Y`` (S, F, 14, 2) and state first ``Y2``
        (S, 14, F x 2), and its direct part ``DyV`` (S, R, F, 2)."""
        C, D, Dy, is_wk = self._outputs()
        cat = {k: np.stack([g[k] for g in self.grid]) for k in ("w", "g", "lag", "wk", "Y", "V")}
        S, F = cat["w"].shape
        return {"w": cat["w"], "g": cat["g"], "lag": cat["lag"], "Y": cat["Y"],
                "fw": np.where(is_wk[None, :, None], cat["wk"][:, None, :], 1.0),
                "Y2": np.ascontiguousarray(np.transpose(cat["Y"], (0, 2, 1, 3))).reshape(S, N_PLANT, F * 2),
                "DyV": np.einsum("rc,sfct->srft", Dy, cat["V"])}

    def _solve_stacked(self, K: np.ndarray, modes: tuple) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`_solve` at every speed at once, state first: ``X`` as (S, 14, F x 2), ``Z = l M^-1 B``
        as (S, 14, F x 4)."""
        st = self._stacked
        S, F = st["w"].shape
        if modes[1] is not None:
            lam, Vc, Wy, Wu = modes
            n = len(lam)
            d = 1.0 / (1j * st["w"][:, None, :] - lam[None, :, None])  # (S, n, F)
            X2 = Vc[None] @ (d[..., None] * (Wy[None] @ st["Y2"]).reshape(S, n, F, 2)).reshape(S, n, F * 2)
            Z3 = Vc[None] @ (d[..., None] * Wu[None, :, None, :]).reshape(S, n, F * 4)
            return X2, Z3
        BK = st["lag"][..., None, None] * (self.B @ K)
        Minv = np.linalg.inv(1j * st["w"][..., None, None] * np.eye(N_PLANT) - self.A - BK)  # (S, F, 14, 14)
        X2 = np.transpose(Minv @ st["Y"], (0, 2, 1, 3)).reshape(S, N_PLANT, F * 2)
        Z3 = np.transpose(st["lag"][..., None, None] * (Minv @ self.B), (0, 2, 1, 3)).reshape(S, N_PLANT, F * 4)
        return X2, Z3

    def cost_grad_hess(self, K: np.ndarray, weights, derivatives: bool = True, modal: bool = True) -> tuple | None:
        """:meth:`cost_grad_variances` with the exact Hessian of the weighted cost and each variance's gradient.

        With ``dh = R_i dK_ij X_j`` (``R = l (D + C_K M^-1 B)``, ``X = M^-1 Y``) the second derivative is
        ``d2h = R dK1 Z dK2 X + R dK2 Z dK1 X``, ``Z = l M^-1 B``, so the Hessian of ``|h|^2`` is
        ``2 Re(dh' conj(dh)) + 2 Re(conj(h) d2h)``: exact, from the same solves as the gradient.

        Parameters
        ----------
        K : ndarray (4, 14)
        weights : ndarray (S, groups, 4), or callable (see :meth:`cost_grad`)
            Nonnegative.
        derivatives : bool
            False: only ``J`` and the variances (a trial step's test), the rest None.
        modal : bool
            As :meth:`cost_grad_variances`.

        Returns
        -------
        (float, ndarray, ndarray, ndarray, ndarray) or None
            ``J``, ``dJ/dK`` (4, 14), the variances (S, groups, 4), ``d2J/dK2`` (56, 56, in ``K.ravel()``'s
            order) and each variance's gradient (S, groups, 4, 56); None when the loop is not stable.
        """
        modes = self._modes(K, modal)
        if modes is None:
            return None
        n_k = 4 * N_PLANT
        J = 0.0
        G = np.zeros(n_k)
        H = np.zeros((n_k, n_k))
        S = len(self.speeds_mps)
        var = np.empty((S, len(GROUPS), 4))
        dvar = np.empty((S, len(GROUPS), 4, n_k))
        C, D, Dy, is_wk = self._outputs()
        for s, g in enumerate(self.grid):
            Z, X, lag, fw, Ck, h, p = self._response(K, s, g, C, D, Dy, is_wk, modes)
            q = g["g"][:, None, None]
            var[s] = np.sum(p * q, axis=(0, 2)).reshape(len(GROUPS), 4)
            w_s = weights(s, var[s]) if callable(weights) else weights[s]
            w = (np.asarray(w_s) / self.passive[s]).reshape(-1)  # (R,)
            J += float(np.sum(w[None, :, None] * q * p))
            if not derivatives:
                continue
            Rw = fw[:, :, None] * (lag[:, None, None] * D[None] + Ck @ Z)  # dh_frt / dK_ij = Rw_fri X_fjt
            E = (q * np.conj(h)) @ np.transpose(X, (0, 2, 1))  # sum_t q conj(h_frt) X_fjt, (F, R, 14)
            dv = 2 * np.einsum("fri,frj->rij", Rw, E).real.reshape(len(w), n_k)  # (R, 56)
            dvar[s] = dv.reshape(len(GROUPS), 4, n_k)
            G += w @ dv
            keep = w > 0
            if not np.any(keep):
                continue
            c = w[None, keep] * g["g"][:, None]  # (F, R')
            Rk = Rw[:, keep]
            # 2 Re sum_frt c conj(dh/dK_ij) dh/dK_kl = 2 Re sum_f (sum_r c conj(R_ri) R_rk)(sum_t conj(X_jt) X_lt)
            Af = np.einsum("fr,fri,frk->fik", c, np.conj(Rk), Rk)
            Bf = np.conj(X) @ np.transpose(X, (0, 2, 1))
            H += 2 * np.einsum("fik,fjl->ijkl", Af, Bf).real.reshape(n_k, n_k)
            # the curvature of h itself: 2 Re sum conj(h) (R_i Z_jk X_l + R_k Z_li X_j), Z = l M^-1 B
            a = np.transpose(Rk, (0, 2, 1)) @ (w[None, keep, None] * E[:, keep])  # (F, 4, 14)
            T = np.einsum("fil,fjk->ijkl", a, Z).reshape(n_k, n_k)
            H += 2 * (T + T.T).real
        if not derivatives:
            return J, None, var, None, None
        return J, G.reshape(4, N_PLANT), var, H, dvar


def _real_times(M: np.ndarray, X: np.ndarray) -> np.ndarray:
    """``M @ X`` for a real ``M`` (r, n) and complex ``X`` (..., n, m) as one real product on ``X``'s real
    and imaginary parts side by side: the same numbers, where a complex product would first make ``M``
    complex (and OpenBLAS ran one of (40, 14) x (14, 120) on threads that spun for 50x the CPU)."""
    X = np.ascontiguousarray(X)
    return (M[None] @ X.view(np.float64)).view(np.complex128)


def _stable(A: np.ndarray) -> bool:
    return bool(np.linalg.eigvals(A).real.max() < 0)


def _tracks(e: np.ndarray) -> np.ndarray:
    """(F, 4, 2): the right track drives FR and RR (delayed), the left FL and RL."""
    z, o = np.zeros_like(e), np.ones_like(e)
    right = np.stack([o, z, e, z], axis=1)
    left = np.stack([z, o, z, e], axis=1)
    return np.stack([right, left], axis=2)


def road_spectrum_model(vehicle: VehicleParams, force_scale_n: float,
                        speeds_mps: tuple[float, ...] = DESIGN_SPEEDS_MPS, points: int = 80,
                        n_min: float = 0.011, n_max: float = 10.0, f_max_hz: float = 150.0,
                        lag_radps: float | None = None) -> RoadSpectrumModel:
    """The design model of :func:`comfort_gain` for ``vehicle``.

    Parameters
    ----------
    vehicle : VehicleParams
    force_scale_n : float
        The force normalization (N), > 0: the actuator's force limit.
    speeds_mps : tuple of float
        The design speeds (m/s).
    points : int
        Log-spaced frequencies per speed, over the road's band ``n_min V``-``n_max V`` (Hz) capped at
        ``f_max_hz`` (the body and wheel respond to nothing above it).
    n_min, n_max : float
        The ISO 8608 band (cycle/m), as the ISO road's defaults.
    f_max_hz : float
    lag_radps : float, optional
        The inner loop's bandwidth (rad/s): the forces act through ``1 / (1 + s / lag_radps)``.

    Returns
    -------
    RoadSpectrumModel

    Raises
    ------
    DesignError
        The passive car is not stable.

    Examples
    --------
    >>> m = road_spectrum_model(VehicleParams(), 13350.0)
    >>> m.passive.shape, len(m.grid[0]["w"])
    ((4, 5, 4), 80)
    """
    car = FullCar(vehicle)
    m = car.minimal
    static = car.static_tyre_load_n
    Z = np.zeros((4, 4))
    rows = {"wk": (m.C_accel, m.D_accel, Z), "accel": (m.C_accel, m.D_accel, Z),
            "tyre": (np.diag(car.k_t / static) @ m.C_tyre, Z, -np.diag(car.k_t / static)),
            "travel": (m.C_deflection, Z, Z),
            "force": (np.zeros((4, N_PLANT)), np.eye(4) / force_scale_n, Z)}
    num, den = wk_polynomials()
    wheelbase = vehicle.a_m + vehicle.b_m
    grid = []
    for V in speeds_mps:
        f = np.geomspace(n_min * V, min(n_max * V, f_max_hz), points)
        w = 2 * np.pi * f
        # displacement PSD per Hz (the class's Gd(n0) cancels in every ratio), times the log-f
        # trapezoid weight: int G df = int G f dln f
        Gd = (f / V / 0.1) ** -2 / V
        dl = np.gradient(np.log(f))
        Vt = _tracks(np.exp(-1j * w * wheelbase / V))
        lag = np.ones_like(w, dtype=complex) if lag_radps is None else 1 / (1 + 1j * w / lag_radps)
        grid.append({"w": w, "g": Gd * f * dl, "V": Vt, "Y": m.B_w @ Vt,
                     "wk": np.polyval(num, 1j * w) / np.polyval(den, 1j * w), "lag": lag})
    model = RoadSpectrumModel(vehicle, tuple(float(v) for v in speeds_mps), m.A, m.B_u, m.B_w, rows, grid,
                              np.ones((len(speeds_mps), len(GROUPS), 4)), float(force_scale_n),
                              None if lag_radps is None else float(lag_radps))
    passive = model.variances(np.zeros((4, N_PLANT)))
    if passive is None:
        raise DesignError("the passive car is not stable")
    passive[:, GROUPS.index("force")] = 1.0  # a passive car uses no force: forces are weighed against the scale
    object.__setattr__(model, "passive", passive)
    return model


def damping_ratios(vehicle: VehicleParams, K: np.ndarray) -> np.ndarray:
    """The damping ratio of every oscillatory mode of ``u = K x`` on ``vehicle``, ascending by frequency.

    Parameters
    ----------
    vehicle : VehicleParams
    K : ndarray (4, >= 14)

    Returns
    -------
    ndarray

    Examples
    --------
    The passive car's wheel hop is its least damped mode:

    >>> round(float(damping_ratios(VehicleParams(), np.zeros((4, 14))).min()), 3)
    0.142
    """
    m = FullCar(vehicle).minimal
    ev = np.linalg.eigvals(m.A + m.B_u @ np.asarray(K)[:, :N_PLANT])
    ev = ev[ev.imag > 0]
    ev = ev[np.argsort(np.abs(ev))]
    return -ev.real / np.abs(ev)


def _pole_penalty(A: np.ndarray, B: np.ndarray, K: np.ndarray, radius: float | None,
                  decay: float | None = None, hessian: bool = False):
    """The pole region's exterior penalty and its gradient in K: ``sum_k max(0, |lambda_k| / radius - 1)^2``
    (the disk) plus ``sum_k max(0, Re lambda_k / decay + 1)^2`` (every pole decays at ``decay`` /s at
    least) over the poles of ``A + B K`` (first-order eigenvalue perturbation: ``d lambda = w' B dK v``
    with ``w' v = 1``). With ``hessian`` also its Hessian (56, 56) ``2 sum_k (d e_k d e_k' + e_k d2 e_k)``
    over the excesses ``e_k``, by second-order perturbation of each simple eigenvalue."""
    lam, V = np.linalg.eig(A + B @ K)
    P = 0.0
    G = np.zeros(K.shape)
    H = np.zeros((K.size, K.size))
    out = np.abs(lam) / radius - 1.0 if radius is not None else np.full(len(lam), -1.0)
    slow = lam.real / decay + 1.0 if decay is not None else np.full(len(lam), -1.0)
    hit = np.flatnonzero((out > 0) | (slow > 0))
    if len(hit):
        Wl = np.linalg.inv(V)
        WB = Wl @ B  # (n, 4)
        for k in hit:
            dlam = np.outer(WB[k], V[:, k])  # d lambda_k / d K
            if hessian:
                # d2 lambda_k = sum_m (w_k' E1 v_m w_m' E2 v_k + w_k' E2 v_m w_m' E1 v_k) / (lambda_k - lambda_m)
                others = np.flatnonzero(np.arange(len(lam)) != k)
                a = (WB[k][None, :, None] * V[:, others].T[:, None, :]).reshape(len(others), -1)
                b = (WB[others][:, :, None] * V[:, k][None, None, :]).reshape(len(others), -1)
                c = 1.0 / (lam[k] - lam[others])
                d2 = (a * c[:, None]).T @ b
                d2 = d2 + d2.T
                dl = dlam.ravel()
            if out[k] > 0:
                P += out[k] ** 2
                d_abs = (np.conj(lam[k]) * dlam).real / abs(lam[k])  # d |lambda| = Re(conj(lambda) d lambda) / |lambda|
                G += 2 * out[k] * d_abs / radius
                if hessian:
                    da = d_abs.ravel()
                    d2_abs = ((np.outer(dl.real, dl.real) + np.outer(dl.imag, dl.imag) + (np.conj(lam[k]) * d2).real)
                              / abs(lam[k]) - np.outer(da, da) / abs(lam[k]))
                    H += 2 * (np.outer(da, da) + out[k] * radius * d2_abs) / radius ** 2
            if slow[k] > 0:
                P += slow[k] ** 2
                G += 2 * slow[k] * dlam.real / decay
                if hessian:
                    H += 2 * (np.outer(dl.real, dl.real) + slow[k] * decay * d2.real) / decay ** 2
    return (float(P), G, H) if hessian else (float(P), G)


def slowest_decay_per_s(vehicle: VehicleParams) -> float:
    """The passive car's slowest decay rate (the least ``-Re lambda`` of its 14 modes), 1/s.

    Parameters
    ----------
    vehicle : VehicleParams

    Returns
    -------
    float

    Examples
    --------
    >>> 0.5 < slowest_decay_per_s(VehicleParams()) < 5.0
    True
    """
    from suspension.model.plant import FullCar

    return float(-np.linalg.eigvals(FullCar(vehicle).minimal.A).real.max())


def comfort_gain(vehicle: VehicleParams, *, force_scale_n: float, tyre_load_ratio: float = 1.0,
                 travel_ratio: float = 1.0, accel_weight: float = 1.0, force_weight: float = 1e-2,
                 max_pole_radps: float | None = None, min_decay_per_s: float | None = None,
                 speeds_mps: tuple[float, ...] = DESIGN_SPEEDS_MPS,
                 lag_radps: float | None = None, K0: np.ndarray | None = None, points: int = 60,
                 max_iterations: int = 3000,
                 newton_iterations: int = NEWTON_ITERATIONS) -> tuple[np.ndarray, dict[str, Any]]:
    """The most comfortable static gain whose road holding and travel on ISO roads are no worse than asked.

    Minimizes the mean over ``speeds_mps`` of Wk-weighted plus ``accel_weight`` x unweighted corner
    acceleration (each over the passive car's) plus ``force_weight`` x (force / scale)^2 on the ISO
    roads (:class:`RoadSpectrumModel`), subject to: at every speed and corner, RMS dynamic tyre load
    <= ``tyre_load_ratio`` and RMS travel <= ``travel_ratio`` times the passive car's. The bounds
    are an exterior quadratic penalty on their excess, aimed 0.3 % inside them, its weight raised
    tenfold until the gain meets them (checked on a grid twice as fine). With ``max_pole_radps``
    every pole of the loop with an ideal actuator is held in that disk the same way (its excess
    penalized), so the inner loop can follow and an ideal-actuator run stays within RK4's reach.
    From the passive car (``K = 0``, always stable), by up to ``newton_iterations`` damped Newton
    steps on the exact cost, gradient and Hessian, then quasi-Newton descent on the exact cost and
    gradient if they stalled; each descent warm-starts from the last.

    Parameters
    ----------
    vehicle : VehicleParams
    force_scale_n : float
        The force normalization (N): the actuator's force limit.
    tyre_load_ratio, travel_ratio : float
        The bounds relative to the passive car, > 0.
    accel_weight, force_weight : float
        Weights of the unweighted acceleration and of the force, >= 0.
    max_pole_radps : float, optional
        The pole region's radius (rad/s).
    min_decay_per_s : float, optional
        Every pole of the loop decays at least this fast (1/s), held as the disk is: a cost that
        rewards a floating body (the springs cancelled, a pole at the origin) is not met there, and
        the blend's common Lyapunov matrix has a margin to work with.
    speeds_mps : tuple of float
        The design speeds.
    lag_radps : float, optional
        The inner loop's bandwidth (rad/s), in the design model: a gain faster than the actuator
        can follow then does badly there, so the descent does not go there.
    K0 : ndarray (4, >= 14), optional
        A stabilizing start (default the passive car, zero).
    points : int
        Frequencies per speed in the descent.
    max_iterations : int
        Quasi-Newton steps per descent.
    newton_iterations : int
        Newton steps (exact Hessian, :meth:`RoadSpectrumModel.cost_grad_hess`, a trust region) that start
        each descent; the quasi-Newton descent runs only when they did not converge. 0: quasi-Newton alone.

    Returns
    -------
    (ndarray, dict)
        The gain (4, 18): the 14 car states, then zeros on the road height (the design
        realization's width), and an info record: ``ratios`` (per group, (S, 4) on the ISO roads),
        ``penalty``, ``force_weight`` (as raised), ``descents``, ``iterations``,
        ``fastest_pole_radps``, ``min_damping_ratio``, ``speeds_mps``, ``cpu_s``.

    Raises
    ------
    DesignError
        The bounds cannot be met.

    Examples
    --------
    >>> K, info = comfort_gain(VehicleParams(), force_scale_n=13350.0)  # doctest: +SKIP
    >>> bool(info["ratios"]["tyre"].max() <= 1.0)  # doctest: +SKIP
    True
    """
    t0 = time.process_time()
    model = road_spectrum_model(vehicle, force_scale_n, speeds_mps, points, lag_radps=lag_radps)
    # the bounds are met with an ideal actuator (what the ARC loop on its continuous command path
    # delivers), checked on a finer grid; the lag only keeps the descent from gains it cannot follow
    fine = road_spectrum_model(vehicle, force_scale_n, speeds_mps, 2 * points)
    scale_b = {"tyre": 1.0, "travel": 1.0}
    sc = _spectrum_scale(model)
    S = len(model.speeds_mps)
    i_t, i_d = GROUPS.index("tyre"), GROUPS.index("travel")
    aim = 1 - 3e-3
    mu_u = float(force_weight)
    # a car symmetric left to right gets a gain that is too: the descent runs in the mirror-symmetric
    # subspace (the eigenvalue penalties of repeated left/right modes would otherwise break the symmetry,
    # and the car would roll on a bump under both wheels)
    sym = _mirror_projection(model.A, model.B)
    K = np.zeros((4, N_PLANT)) if K0 is None else np.asarray(K0, dtype=float)[:, :N_PLANT].copy()
    K = sym(K)
    # the descent's coordinates: K = L U z, L the per-state scaling then the mirror projection (56 x 56),
    # U an orthonormal basis of the gains it keeps (the mirror-symmetric ones on a symmetric car)
    scv = np.tile(sc, 4)
    L = np.column_stack([sym(e.reshape(4, N_PLANT)).ravel() for e in np.eye(4 * N_PLANT)]) * scv[None, :]
    _, sv, vh = np.linalg.svd(L)
    U = vh[sv > 1e-9 * sv.max()].T
    if not model.stable(K):
        K = np.zeros((4, N_PLANT))
    rho = 1e2
    iterations = descents = 0
    for descents in range(1, 16):
        base = np.zeros((S, len(GROUPS), 4))
        base[:, GROUPS.index("wk")] = 1.0 / S
        base[:, GROUPS.index("accel")] = accel_weight / S
        base[:, GROUPS.index("force")] = mu_u / S

        def f(z: np.ndarray, derivatives: bool, base=base, rho=rho) -> tuple | None:
            Kk = (L @ (U @ z)).reshape(4, N_PLANT)
            bound = {i_t: (tyre_load_ratio * aim * scale_b["tyre"]) ** 2,
                     i_d: (travel_ratio * aim * scale_b["travel"]) ** 2}
            hinges: list[np.ndarray] = []

            def weights(s: int, v: np.ndarray, base=base, rho=rho) -> np.ndarray:
                # the penalty's gradient is that of a variance weighted by 2 rho hinge at this point
                hinge = np.zeros_like(v)
                for gi, b in bound.items():
                    hinge[gi] = np.maximum(v[gi] / model.passive[s, gi] - b, 0.0)
                hinges.append(hinge)
                return base[s] + 2 * rho * hinge

            out = model.cost_grad_hess(Kk, weights, derivatives)
            if out is None:
                return None  # outside the stable set: the trust region shrinks
            _, G, v, H, dv = out
            hinge = np.array(hinges)
            # the cost has rho hinge^2 where the weighted variances carry 2 rho hinge x variance
            J = float(np.sum(base * v / model.passive)) + rho * float(np.sum(hinge ** 2))
            pole = max_pole_radps is not None or min_decay_per_s is not None
            r_disk = None if max_pole_radps is None else max_pole_radps * aim
            r_decay = None if min_decay_per_s is None else min_decay_per_s / aim
            if not derivatives:
                return (J + (rho * _pole_penalty(model.A, model.B, Kk, r_disk, r_decay)[0] if pole else 0.0),)
            G = G.ravel()
            # the hinge's own curvature: 2 rho (d var / passive)(d var / passive)' where it is active
            on = hinge > 0
            if np.any(on):
                dvp = (dv / model.passive[..., None])[on]
                H = H + 2 * rho * dvp.T @ dvp
            if pole:  # the pole region: the same penalty
                Pp, Gp, Hp = _pole_penalty(model.A, model.B, Kk, r_disk, r_decay, hessian=True)
                J += rho * Pp
                G = G + rho * Gp.ravel()
                H = H + rho * Hp
            LU = L @ U
            return J, LU.T @ G, LU.T @ H @ LU

        k0, converged, hz = (K / sc).ravel(), False, []
        if newton_iterations:
            z, nit, converged = _trust_newton(f, U.T @ k0, newton_iterations, hessian_out=hz)
            iterations += nit
            k0 = U @ z
        if not converged:  # quasi-Newton on the cost and gradient alone, from where Newton stopped
            def fg(k: np.ndarray, base=base, rho=rho) -> tuple[float, np.ndarray]:
                Kk = sym(k.reshape(4, N_PLANT) * sc)
                bound_t = (tyre_load_ratio * aim * scale_b["tyre"]) ** 2
                bound_d = (travel_ratio * aim * scale_b["travel"]) ** 2
                pen = [0.0]

                def weights(s: int, v: np.ndarray, base=base, rho=rho) -> np.ndarray:
                    # the penalty's gradient is that of a variance weighted by 2 rho hinge at this point
                    hinge = np.zeros_like(v)
                    hinge[i_t] = np.maximum(v[i_t] / model.passive[s, i_t] - bound_t, 0.0)
                    hinge[i_d] = np.maximum(v[i_d] / model.passive[s, i_d] - bound_d, 0.0)
                    pen[0] += rho * float(np.sum(hinge ** 2))
                    return base[s] + 2 * rho * hinge

                out = model.cost_grad_variances(Kk, weights)
                if out is None:
                    return 1e300, np.zeros_like(k)  # outside the stable set: the line search steps back
                Jw, G, v = out
                # Jw carries the hinge terms at 2 rho hinge x variance; the cost itself has rho hinge^2
                J = float(np.sum(base * v / model.passive)) + pen[0]
                if max_pole_radps is not None or min_decay_per_s is not None:  # the pole region: the same penalty
                    Pp, Gp = _pole_penalty(model.A, model.B, Kk,
                                           None if max_pole_radps is None else max_pole_radps * aim,
                                           None if min_decay_per_s is None else min_decay_per_s / aim)
                    J += rho * Pp
                    G = G + rho * Gp
                return J, (sym(G) * sc).ravel()

            options = {"maxiter": max_iterations, "gtol": 1e-7}
            if hz:  # from Newton's curvature where it stopped, not the identity: far fewer steps
                options["hess_inv0"] = _inverse_hessian_start(U, hz[0])
            res = optimize.minimize(fg, k0, jac=True, method="BFGS", options=options)
            iterations += int(res.nit)
            k0 = res.x
        K = sym(k0.reshape(4, N_PLANT) * sc)
        lam = np.linalg.eigvals(model.A + model.B @ K)
        fastest, slowest = float(np.abs(lam).max()), float(-lam.real.max())
        r = fine.ratios(K)
        if r is None:
            raise DesignError("the descent left the stable set")
        ok_t, ok_d = r["tyre"].max() <= tyre_load_ratio, r["travel"].max() <= travel_ratio
        if ok_t and ok_d and (max_pole_radps is None or fastest <= max_pole_radps) \
                and (min_decay_per_s is None or slowest >= min_decay_per_s):
            return np.hstack([K, np.zeros((4, 4))]), {
                "ratios": r, "penalty": rho, "force_weight": mu_u, "descents": descents, "iterations": iterations,
                "fastest_pole_radps": fastest, "slowest_decay_per_s": slowest,
                "min_damping_ratio": float(damping_ratios(vehicle, K).min()),
                "speeds_mps": list(model.speeds_mps), "cpu_s": time.process_time() - t0}
        # the lagged model met a bound the ideal actuator misses by a little: aim that much inside it
        lagged = model.ratios(K)
        for name, ok, b in (("tyre", ok_t, tyre_load_ratio), ("travel", ok_d, travel_ratio)):
            if not ok and lagged[name].max() <= b * aim * scale_b[name] * (1 + 1e-3):
                scale_b[name] *= b * aim / float(r[name].max())
        rho *= 10.0
    raise DesignError(f"no gain met RMS tyre load <= {tyre_load_ratio:g} x and travel <= {travel_ratio:g} x the"
                      " passive car's on ISO roads at " + ", ".join(f"{v:g}" for v in speeds_mps) + " m/s"
                      + ("" if max_pole_radps is None else f" with its poles within {max_pole_radps:.4g} rad/s")
                      + ("" if min_decay_per_s is None else f", each decaying at {min_decay_per_s:.3g}/s or faster")
                      + f" in {descents} descents")


def _trust_newton(f, z0: np.ndarray, max_iterations: int, gtol: float = 1e-7, stall: int = 15,
                  hessian_out: list | None = None):
    """Minimize ``f`` from ``z0`` by Newton steps on its exact Hessian, damped (Levenberg-Marquardt:
    ``(H + (floor + mu) I) step = -grad``, ``floor`` lifting the Hessian's most negative eigenvalue to
    zero) with ``mu`` adapted by the ratio of the actual to the predicted decrease, until the
    gradient's largest entry is below ``gtol``, or no step decreases ``J``, or ``stall`` steps did not
    reduce it tenfold, or ``max_iterations``;
    ``(z, iterations, converged)``, converged when the gradient met ``gtol``.

    ``f(z, derivatives)`` returns ``(J, grad, Hessian)``, or ``(J,)`` without derivatives, or None
    outside its domain (the step is then shortened). ``hessian_out``, a list, gets the Hessian at the
    returned ``z`` appended (a quasi-Newton tail's start)."""
    z, nit, converged, H = _trust_newton_steps(f, z0, max_iterations, gtol, stall)
    if hessian_out is not None:
        hessian_out.append(H)
    return z, nit, converged


def _trust_newton_steps(f, z0: np.ndarray, max_iterations: int, gtol: float, stall: int):
    from scipy.linalg import eigh

    z = np.asarray(z0, dtype=float)
    cur = f(z, True)
    if cur is None:
        raise DesignError("the descent's start is not stable")
    J, g, H = cur
    mu = 1e-3 * max(float(np.abs(np.diag(H)).max()), 1e-12)
    history = []
    for it in range(max_iterations):
        gmax = float(np.abs(g).max())
        if gmax < gtol:
            return z, it, True, H
        history.append(gmax)
        if len(history) > stall and min(history[-stall:]) > 0.1 * history[-stall - 1]:
            return z, it, False, H  # no longer converging as Newton does (a hinge or a pole switching on and off)
        ev, Vh = eigh(H)  # numpy's spent 40x the CPU in its BLAS threads on 2 busy cores
        floor = max(0.0, -float(ev.min()))
        gv = Vh.T @ g
        while True:
            step = -Vh @ (gv / (ev + floor + mu))
            pred = -(g @ step + 0.5 * step @ H @ step)
            trial = f(z + step, False)
            if trial is not None and trial[0] < J:
                ratio = (J - trial[0]) / pred if pred > 0 else 0.0
                mu *= 0.2 if ratio > 0.75 else (1.0 if ratio > 0.25 else 3.0)
                break
            mu *= 4.0
            if mu > 1e12 * max(float(np.abs(ev).max()), 1e-12):
                return z, it, False, H  # no step decreases J here
        z = z + step
        J, g, H = f(z, True)
    return z, max_iterations, bool(np.abs(g).max() < gtol), H


def _inverse_hessian_start(U: np.ndarray, Hz: np.ndarray, floor: float = 1e-6) -> np.ndarray:
    """The quasi-Newton descent's first inverse Hessian in its coordinates ``k = U z`` from Newton's
    Hessian ``Hz`` in ``z``: ``U Hz^-1 U'`` with ``Hz``'s eigenvalues lifted to ``floor`` x its largest
    (positive definite where Newton stalled on a negative curvature), the identity across ``U``'s
    complement (the gradient has no part there)."""
    from scipy.linalg import eigh

    ev, Q = eigh(0.5 * (Hz + Hz.T))
    ev = np.maximum(ev, floor * max(float(ev.max()), 1e-300))
    W = U @ Q
    out = (W / ev[None, :]) @ W.T + (np.eye(len(U)) - U @ U.T)
    return 0.5 * (out + out.T)


def _mirror_projection(A: np.ndarray, B: np.ndarray):
    """``K -> (K + Mu K Mx) / 2`` when the car is its own mirror image (``Mx A Mx = A``, ``Mx B Mu = B``:
    roll negated, left and right corners swapped), else the identity. The map is an orthogonal
    projection, so it is its own adjoint: the gradient is projected the same way."""
    Mx = np.zeros((N_PLANT, N_PLANT))
    for i, j, sgn in ((0, 0, 1), (1, 1, 1), (2, 2, -1), (3, 4, 1), (4, 3, 1), (5, 6, 1), (6, 5, 1)):
        Mx[i, j] = Mx[i + 7, j + 7] = sgn
    Mu = np.zeros((4, 4))
    for i, j in ((0, 1), (1, 0), (2, 3), (3, 2)):
        Mu[i, j] = 1.0
    tol = 1e-10 * max(np.abs(A).max(), 1.0)
    if np.abs(Mx @ A @ Mx - A).max() > tol or np.abs(Mx @ B @ Mu - B).max() > 1e-10 * np.abs(B).max():
        return lambda K: K
    return lambda K: 0.5 * (K + Mu @ K @ Mx)


def _spectrum_scale(model: RoadSpectrumModel) -> np.ndarray:
    """Per car state, the force scale over the passive car's RMS of that state on the first design
    road: gains in these units are O(1), which keeps the quasi-Newton steps well scaled for any car."""
    g = model.grid[0]
    Minv = np.linalg.inv(1j * g["w"][:, None, None] * np.eye(N_PLANT) - model.A)
    X = Minv @ g["Y"]
    rms = np.sqrt(np.sum((X.real ** 2 + X.imag ** 2) * g["g"][:, None, None], axis=(0, 2)))
    return model.force_scale_n / rms
