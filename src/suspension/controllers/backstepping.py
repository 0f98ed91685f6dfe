"""Backstepping active suspension for the full car: the paper's comparison controller.

The paper compares against the authors' earlier "conventional Backstepping" design, which it does
not give. This is the standard full-car backstepping design in the manner of Yagiz & Hacioglu
(2008, Control Engineering Practice 16(12)): it drives the body's heave, pitch and roll to zero.

With ``q = [z, theta, phi]`` and per-DoF gains ``c1, c2 > 0``::

    e1 = q,  alpha = -c1 e1,  e2 = q' - alpha = q' + c1 q
    V = (|e1|^2 + |e2|^2) / 2,  V' = -c1 |e1|^2 - c2 |e2|^2  when
    q'' = -(1 + c1 c2) q - (c1 + c2) q'

The body generalized force that gives this, minus what the passive spring and damper already
apply, is allocated to the four corners by the minimum-norm (pseudo-inverse) map of the corner
geometry: the warp pattern, which moves no body coordinate, gets no force.

That law alone cancels the spring and damper on the wheels as well (a corner force acts on the
body and, with the opposite sign, on its wheel): in heave, pitch and roll the wheels keep only
the tyre, and their ~9 Hz hop is undamped. A wheel (groundhook) damper gives the damping back:
each corner adds ``c_w z_u'`` (``z_u'`` the wheel's absolute vertical velocity), so the wheel
sees ``-c_w z_u'``, with ``c_w = wheel_damping_factor * c_s`` (that corner's passive damper
coefficient). The body's own feedback is the paper's; the body now also feels ``T' c_w z_u'``.
The default factor, 1.25, is the smallest round value (to 0.25) at which every wheel-hop mode
of the linearized closed loop decays at least as fast as the passive car's fastest (Table 2
car: real parts -9.2/s against the passive -8.3 to -8.6/s; factor 1 gives -7.4/s).
Bump stops are not in the controller's model. Forces are saturated at the actuator limit.
"""

from __future__ import annotations

import numpy as np

from suspension.model.params import VehicleParams
from suspension.model.plant import FullCar
from suspension.validation import check_number

__all__ = ["BacksteppingController", "WHEEL_DAMPING_FACTOR"]

WHEEL_DAMPING_FACTOR = 1.25
"""Default wheel (groundhook) damping, in multiples of each corner's passive damper coefficient."""


class BacksteppingController:
    """Outer controller ``u = pinv(T') (M_b q''_des - T' f_passive) + c_w z_u'``.

    ``q''_des = -(1 + c1 c2) q - (c1 + c2) q'`` (body heave, pitch, roll to zero),
    ``f_passive = -k_s d - c_s d'`` the passive corner forces on the body (``d = T q - z_u``),
    ``c_w = wheel_damping_factor * c_s`` per corner: a damper on each wheel's absolute velocity
    that keeps the wheel hop damped (module docstring). The result is saturated at
    ``force_limit_n``; before saturation the law is linear in the state.

    Parameters
    ----------
    vehicle : VehicleParams, optional
        The car the law is written for; default the paper's Table 2.
    c1, c2 : float
        Backstepping gains (1/s), finite and > 0.
    force_limit_n : float
        Forces are saturated here (N).
    wheel_damping_factor : float
        ``c_w / c_s``, the wheel damper in multiples of that corner's passive damper coefficient
        (dimensionless), finite and >= 0; 0 is the paper's law without wheel damping. Default
        :data:`WHEEL_DAMPING_FACTOR` (1.25).

    Raises
    ------
    ParameterError
        ``c1`` or ``c2`` not a finite number > 0, ``wheel_damping_factor`` not a finite number >= 0.

    Examples
    --------
    >>> ctrl = BacksteppingController(c1=5.0)
    >>> ctrl.name, ctrl.wheel_damping_ns_per_m.tolist()  # 1.25 x the Table 2 dampers
    ('backstepping', [1250.0, 1250.0, 1250.0, 1250.0])
    """

    name = "backstepping"

    def __init__(self, vehicle: VehicleParams | None = None, c1: float = 10.0, c2: float = 10.0,
                 force_limit_n: float = np.inf,
                 wheel_damping_factor: float = WHEEL_DAMPING_FACTOR) -> None:
        for k, v in (("c1", c1), ("c2", c2)):
            check_number(f"backstepping.{k}", v, lo=0.0, unit="1/s", whole=True)
        check_number("backstepping.wheel_damping_factor", wheel_damping_factor, lo=0.0, strict=False,
                     whole=True)
        self.car = FullCar(vehicle)
        self.c1, self.c2 = c1, c2
        self.force_limit_n = force_limit_n
        self.wheel_damping_factor = float(wheel_damping_factor)
        self.wheel_damping_ns_per_m = self.wheel_damping_factor * self.car.c_s  # (4,) c_w per corner
        self.alloc = np.linalg.pinv(self.car.T.T)  # (4,3): generalized body force -> corner forces

    def __call__(self, obs, car) -> np.ndarray:
        """The forces that give the body ``q''_des`` plus the wheel dampers' ``c_w z_u'``, saturated.

        Parameters
        ----------
        obs : Observation
            The plant state and road of N scenarios at this sample.
        car : CarBatch
            Their vehicles.

        Returns
        -------
        ndarray
            (N, 4) desired corner forces (N), FR, FL, RR, RL.
        """
        x = obs.x
        q, qd = x[:, 0:3], x[:, 7:10]
        c1, c2 = self.c1, self.c2
        qdd_des = -(1 + c1 * c2) * q - (c1 + c2) * qd
        fc = self.car
        d = q @ fc.T.T - x[:, 3:7]
        dd = qd @ fc.T.T - x[:, 10:14]
        f_passive = -fc.k_s * d - fc.c_s * dd  # corner forces on the body
        w_needed = qdd_des * fc.body_inertia - f_passive @ fc.T
        u = w_needed @ self.alloc.T + self.wheel_damping_ns_per_m * x[:, 10:14]
        return np.clip(u, -self.force_limit_n, self.force_limit_n)
