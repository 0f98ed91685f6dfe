"""Electrohydraulic actuators of eq. (42) and their inner loops: ARC (eq. 46) and backstepping.

Per corner, the actuator force obeys (Merritt's model; docs/assumptions.md, "Actuator and inner loop")::

    F_a' = theta [-q1 (y_s' - y_u') + q2 g] + k_f (y_s'' - y_u''),
    g = x_s sqrt(P_s - sgn(x_s) F_a / A)

The paper prints ``+q1``; with ``q1 = A^2 > 0`` the piston motion must *lower* the load pressure
when the suspension extends, so the relative velocity enters with a minus sign here.
The valve cannot push the load pressure past supply (the root's argument is clipped at 0), and a
relief valve stops ``|F_a|`` at ``pressure_margin * P_s * A`` against the piston-velocity term.

The desired force of the outer loop (held over each step) passes a second-order Butterworth
command filter at ``command_filter_hz``; the inner loop tracks the filtered force ``F_c`` and
uses its exact derivative ``F_c'``, as ARC's model compensation needs ``F_d'``.

ARC (eq. 46), with ``Z = F_a - F_c`` and the regressor ``phi = -q1 v + q2 g_a``::

    g_a = (q1 v + (F_c' - c1 Z - k_f a) / theta_hat) / q2
    g_s = -Z (theta_M - theta_m)^2 phi^2 / (4 eps1 theta_m q2)           (Lemma 3)
         (its gain on Z, seen at theta_M, capped at robust_gain_max_per_s for the time step)
    theta_hat' = Proj[eta Z phi]  within [theta_m, theta_M]

The paper's ``eta = 10`` cannot move ``theta ~ 4e11`` (``Z phi ~ 1e-6``), so the adaptation runs
on the normalized parameter ``theta_hat / theta_nominal`` with forces normalized by
``force_ref_n``: ``r' = Proj[eta (Z / F_ref) (theta_nominal phi / F_ref)]``. Backstepping is the
same law with ``theta_hat = theta_nominal`` fixed and no robust term.
"""

from __future__ import annotations

import numpy as np

from suspension.exceptions import ParameterError
from suspension.model.params import ActuatorParams, ArcParams

__all__ = ["HydraulicInnerLoop", "LAWS"]

LAWS = ("arc", "backstepping")


class HydraulicInnerLoop:
    """Four hydraulic actuators under ARC or backstepping force tracking (engine inner loop).

    State per scenario (each block four corners): ``F_a``, ``F_c``, ``F_c'``, ``r = theta_hat /
    theta_nominal`` and, with a valve lag, the spool position ``x_s``.
    """

    def __init__(self, actuator: ActuatorParams | None = None, arc: ArcParams | None = None,
                 law: str = "arc") -> None:
        if law not in LAWS:
            raise ParameterError(f"inner law = {law!r}: must be one of {', '.join(LAWS)}")
        self.p = actuator or ActuatorParams()
        self.g = arc or ArcParams()
        self.law = law
        self.name = law
        self.lag = self.p.valve_time_constant_s > 0
        self.n_states = 20 if self.lag else 16
        self.force_limit_n = self.p.force_limit_n
        p = self.p
        self._r_min = p.theta_min / p.theta_nominal
        self._r_max = p.theta_max / p.theta_nominal
        self._wc = 2 * np.pi * p.command_filter_hz

    # ------------------------------------------------------------------ RK4 step limit
    @property
    def hydraulic_stiffness_npm(self) -> float:
        """``theta q1`` (N/m): the piston's stiffness against suspension motion when the valve
        saturates (below saturation the law's ``+q1 v`` term cancels it)."""
        return self.p.theta * self.p.q1_m4

    def force_loop_rate_per_s(self) -> float:
        """The fastest rate ``k`` (1/s) of the force-error loop ``Z' = -k Z``.

        With the spool following its command, ``x_s sqrt(head) = g`` and
        ``F_a' = (theta / theta_hat)(F_c' - c1 Z - k_f a) + theta q2 g_s + k_f a``, so
        ``Z' = -(c1 theta / theta_hat) Z - (theta / theta_M) min(k_s, cap) Z + ...``. Worst case:
        ``theta_hat`` at ``theta_min`` and the robust gain at its cap (ARC);
        ``c1 theta / theta_nominal`` for backstepping (fixed ``theta_hat``, no robust term). Below
        the cap the robust gain's own slope in ``Z`` is not linearized further.
        """
        p, g = self.p, self.g
        if self.law == "arc":
            return g.c1 * p.theta / p.theta_min + g.robust_gain_max_per_s * p.theta / p.theta_max
        return g.c1 * p.theta / p.theta_nominal

    def rk4_modes(self) -> list:
        """The inner loop's eigenvalues for RK4's step limit (:mod:`suspension.model.stability`): the
        command filter's Butterworth pair, the force-error loop and, with a valve lag ``tau``,
        the pair ``s^2 + s / tau + k / tau = 0`` of force loop and spool."""
        from suspension.model.stability import Mode

        p, g = self.p, self.g
        wc = self._wc
        k = self.force_loop_rate_per_s()
        gains = (f"c1 = {g.c1:g} 1/s, robust gain cap {g.robust_gain_max_per_s:g} 1/s,"
                 f" theta/theta_min = {p.theta / p.theta_min:.3g}") if self.law == "arc" else (
                 f"c1 = {g.c1:g} 1/s, theta/theta_nominal = {p.theta / p.theta_nominal:.3g}")
        out = [Mode("command filter", complex(wc * np.exp(0.75j * np.pi)),
                    f"command_filter_hz = {p.command_filter_hz:g}")]
        if self.lag:
            tau = p.valve_time_constant_s
            for r in np.roots([1.0, 1.0 / tau, k / tau]):
                out.append(Mode(f"{self.law} force loop with the valve lag", complex(r),
                                f"valve_time_constant_s = {tau:g}, {gains}"))
        else:
            out.append(Mode(f"{self.law} force loop", complex(-k), gains))
        return out

    # ------------------------------------------------------------------ state layout
    def initial_state(self, n: int) -> np.ndarray:
        s = np.zeros((n, self.n_states))
        s[:, 12:16] = 1.0  # theta_hat starts at theta_nominal
        return s

    def force(self, s: np.ndarray) -> np.ndarray:
        return np.clip(s[:, 0:4], -self.force_limit_n, self.force_limit_n)

    def project(self, s: np.ndarray) -> np.ndarray:
        """Keep theta_hat inside [theta_m, theta_M] after every step (RK4 stages may overshoot)."""
        s[:, 12:16] = np.clip(s[:, 12:16], self._r_min, self._r_max)
        s[:, 0:4] = np.clip(s[:, 0:4], -self.force_limit_n, self.force_limit_n)
        return s

    # ------------------------------------------------------------------ control law
    def _law(self, s: np.ndarray, rel_vel: np.ndarray, rel_acc: np.ndarray):
        p, g = self.p, self.g
        fa, fc, fcd = s[:, 0:4], s[:, 4:8], s[:, 8:12]
        z = fa - fc
        if self.law == "arc":
            r = np.clip(s[:, 12:16], self._r_min, self._r_max)
        else:
            r = np.ones_like(fa)
        theta_hat = r * p.theta_nominal
        phi = (fcd - g.c1 * z - p.kf * rel_acc) / theta_hat  # desired -q1 v + q2 g
        g_a = (phi + p.q1_m4 * rel_vel) / p.q2
        if self.law == "arc":
            # Lemma 3's gain on Z, as the force loop sees it at theta_M, capped for the time step
            k_s = p.theta_max * (p.theta_max - p.theta_min) ** 2 * phi ** 2 / (4 * g.epsilon1 * p.theta_min)
            g_s = -z * np.minimum(k_s, g.robust_gain_max_per_s) / (p.theta_max * p.q2)
        else:
            g_s = 0.0
        return z, r, phi, g_a + g_s

    def _spool_command(self, g_cmd: np.ndarray, fa: np.ndarray) -> np.ndarray:
        p = self.p
        head = p.supply_pressure_pa - np.sign(g_cmd) * fa / p.piston_area_m2
        x = g_cmd / np.sqrt(np.maximum(head, 1e-3 * p.supply_pressure_pa))
        return np.clip(x, -p.spool_limit_m, p.spool_limit_m)

    def derivative(self, s: np.ndarray, f_desired: np.ndarray, rel_vel: np.ndarray,
                   rel_acc: np.ndarray) -> np.ndarray:
        p, g = self.p, self.g
        fa, fc, fcd = s[:, 0:4], s[:, 4:8], s[:, 8:12]
        z, r, phi, g_cmd = self._law(s, rel_vel, rel_acc)
        x_cmd = self._spool_command(g_cmd, fa)
        x_s = s[:, 16:20] if self.lag else x_cmd
        head = np.maximum(p.supply_pressure_pa - np.sign(x_s) * fa / p.piston_area_m2, 0.0)
        fa_dot = p.theta * (-p.q1_m4 * rel_vel + p.q2 * x_s * np.sqrt(head)) + p.kf * rel_acc
        cap = self.force_limit_n
        fa_dot = np.where(((fa >= cap) & (fa_dot > 0)) | ((fa <= -cap) & (fa_dot < 0)), 0.0, fa_dot)
        wc = self._wc
        fcdd = wc * wc * (f_desired - fc) - np.sqrt(2.0) * wc * fcd
        out = np.empty_like(s)
        out[:, 0:4] = fa_dot
        out[:, 4:8] = fcd
        out[:, 8:12] = fcdd
        if self.law == "arc":
            fr = g.force_ref_n
            rate = g.eta * (z / fr) * (p.theta_nominal * phi / fr)
            rate = np.where(((r >= self._r_max) & (rate > 0)) | ((r <= self._r_min) & (rate < 0)), 0.0, rate)
            out[:, 12:16] = rate
        else:
            out[:, 12:16] = 0.0
        if self.lag:
            out[:, 16:20] = (x_cmd - x_s) / p.valve_time_constant_s
        return out

    def signals(self, s: np.ndarray, f_desired: np.ndarray, rel_vel: np.ndarray,
                rel_acc: np.ndarray) -> dict[str, np.ndarray]:
        z, r, phi, g_cmd = self._law(s, rel_vel, rel_acc)
        spool = s[:, 16:20] if self.lag else self._spool_command(g_cmd, s[:, 0:4])
        out = {"spool": spool, "force_filtered": s[:, 4:8].copy()}
        if self.law == "arc":
            out["theta_hat"] = s[:, 12:16] * self.p.theta_nominal  # the carried state, unclipped
        return out
