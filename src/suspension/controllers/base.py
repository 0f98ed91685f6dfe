"""Observation, OuterController, PassiveController (moved from suspension.simulation.engine), and
the boundary check of a user's controller output (:func:`check_forces`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from suspension.exceptions import ControllerOutputError, ParameterTypeError
from suspension.model.batch import CarBatch
from suspension.validation import short_repr

__all__ = ['Observation', 'OuterController', 'PassiveController', 'check_forces', 'check_outer_controller',
           'controller_label', 'nonfinite_force']


@dataclass(frozen=True)
class Observation:
    """What the outer controller sees at a sample: time, plant state and road under each corner.

    Attributes
    ----------
    t : float
        Time (s).
    x : ndarray
        (N, 14) plant states of the minimal realization (``FullCar().minimal.states``: heave (m),
        pitch, roll (rad), wheel heights (m), then their rates).
    road_m : ndarray
        (N, 4) road displacement under each corner FR, FL, RR, RL (m).
    road_vel_mps : ndarray
        (N, 4) its rate (m/s).
    force_n : ndarray
        (N, 4) the actuator forces applied at this instant (N).

    Examples
    --------
    >>> import numpy as np
    >>> obs = Observation(0.0, np.zeros((2, 14)), np.zeros((2, 4)), np.zeros((2, 4)), np.zeros((2, 4)))
    >>> obs.x.shape[0]  # scenarios
    2
    """

    t: float
    x: np.ndarray  # (N,14)
    road_m: np.ndarray  # (N,4)
    road_vel_mps: np.ndarray  # (N,4)
    force_n: np.ndarray  # (N,4) actual actuator forces at this instant


class OuterController(Protocol):
    """State (and road) -> four desired corner forces (N), batch-wise.

    Any object with a ``name`` and this call is an outer controller; the engine samples it once
    per step and holds its force over the step (a PDC-form one also runs inside the compiled
    loop, :func:`suspension.simulation.engine.simulate`).

    Attributes
    ----------
    name : str
        The controller's name in outputs (``Results.meta["controller"]``).

    Notes
    -----
    ``controller(obs, car)`` takes an :class:`Observation` of N scenarios and their
    :class:`~suspension.model.batch.CarBatch`, and returns the desired forces (N, 4) in N.

    Examples
    --------
    >>> ctrl: OuterController = PassiveController()
    >>> ctrl.name
    'passive'
    """

    name: str

    def __call__(self, obs: Observation, car: CarBatch) -> np.ndarray:
        """The desired forces of one sample.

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
        ...


class PassiveController:
    """No actuator force: the passive car.

    Examples
    --------
    >>> import numpy as np
    >>> from suspension import VehicleParams
    >>> obs = Observation(0.0, np.zeros((2, 14)), np.zeros((2, 4)), np.zeros((2, 4)), np.zeros((2, 4)))
    >>> PassiveController()(obs, CarBatch(VehicleParams(), n=2)).tolist()
    [[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]]
    """

    name = "passive"

    def __call__(self, obs: Observation, car: CarBatch) -> np.ndarray:
        """Zero force for every scenario.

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
        return np.zeros((obs.x.shape[0], 4))




def controller_label(controller: object) -> str:
    """How messages name a controller: its ``name``, else its class (or function) name, quoted.

    Parameters
    ----------
    controller : object

    Returns
    -------
    str

    Examples
    --------
    >>> controller_label(PassiveController()), controller_label(lambda obs, car: None)
    ("'passive' (PassiveController)", "'<lambda>' (a function)")
    """
    name = getattr(controller, "name", None)
    kind = type(controller).__name__
    if not isinstance(name, str) or not name:
        name = getattr(controller, "__qualname__", None) or getattr(controller, "__name__", None) or kind
    what = "a function" if kind in ("function", "builtin_function_or_method", "method") else kind
    return f"{name!r} ({what})"


def check_outer_controller(controller: object, name: str = "controller") -> object:
    """Refuse what is not an outer controller: ``None`` (the passive car is named:
    :class:`PassiveController`, ``make_controller("passive", cfg)``) or a value that cannot be called.

    Parameters
    ----------
    controller : object
    name : str
        The parameter, for the message.

    Returns
    -------
    object
        ``controller``.

    Raises
    ------
    ParameterTypeError

    Examples
    --------
    >>> check_outer_controller(None)
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterTypeError: controller = None: must be an outer controller, a callable ...
    """
    if controller is None or not callable(controller):
        raise ParameterTypeError(f"{name} = {short_repr(controller)}: must be an outer controller, a callable"
                                 " (obs, car) -> (N, 4) forces; for the passive car give PassiveController() (or"
                                 " the name 'passive' to simulate)")
    return controller


def check_forces(controller: object, forces: object, n: int, what: str = "returned", *,
                 finite: bool = True) -> np.ndarray:
    """The desired forces an outer controller returned, checked at the boundary: exactly ``(n, 4)``
    (one row per scenario, one force in N per corner FR, FL, RR, RL), real numbers, every one finite.

    A user's controller is Python: nothing it returns reaches the compiled loop before this check,
    so a wrong shape is never read as memory beyond the array. The engines pass ``finite=False``
    and stop a scenario whose force is not finite themselves (:func:`nonfinite_force`): it
    diverged, and the others run on.

    Parameters
    ----------
    controller : object
        The controller (its ``name`` or class names it in the message).
    forces : array_like
        What it returned.
    n : int
        The number of scenarios it was given.
    what : str
        What the value is, for the message (``returned``, ``rate returned``).
    finite : bool
        Refuse a force that is not finite (False: leave that to the caller).

    Returns
    -------
    ndarray
        ``(n, 4)`` float64, C-contiguous (a copy when the input was another type).

    Raises
    ------
    ControllerOutputError
        Naming the controller, what it returned (shape, dtype or the first bad value) and what is allowed.

    Examples
    --------
    >>> import numpy as np
    >>> check_forces(PassiveController(), np.zeros((2, 4)), 2).shape
    (2, 4)
    >>> check_forces(PassiveController(), np.zeros((1, 3)), 1)
    Traceback (most recent call last):
    ...
    suspension.exceptions.ControllerOutputError: controller 'passive' (PassiveController) returned ... (1, 3); must ...
    """
    if type(forces) is np.ndarray and forces.shape == (n, 4) and forces.dtype == np.float64 \
            and forces.flags.c_contiguous and (not finite or np.isfinite(forces).all()):
        return forces  # the common case, at every step: nothing to convert or say
    who = f"controller {controller_label(controller)} {what}"
    rule = f"must be ({n}, 4): one row per scenario ({n}) and one force (N) per corner FR, FL, RR, RL"
    if isinstance(forces, np.ndarray):
        arr = forces
    else:
        try:
            arr = np.asarray(forces)
        except (ValueError, TypeError):
            raise ControllerOutputError(f"{who} {short_repr(forces)}, which is not an array; {rule}") from None
    if arr.shape != (n, 4):
        shown = f"forces of shape {arr.shape}" if arr.dtype != object or arr.ndim else short_repr(forces)
        raise ControllerOutputError(f"{who} {shown}; {rule}")
    if arr.dtype.kind not in "fiu":
        raise ControllerOutputError(f"{who} forces of dtype {arr.dtype} ({short_repr(forces)}); must be real numbers"
                                    " (float or int), N")
    arr = np.ascontiguousarray(arr, dtype=float)
    if finite and not np.isfinite(arr).all():
        i = int(np.flatnonzero(~np.isfinite(arr).all(axis=1))[0])
        raise ControllerOutputError(f"{who} {nonfinite_force(controller, arr[i])} at scenario {i}; every force must"
                                    " be a finite number (N)")
    return arr


def nonfinite_force(controller: object, row: np.ndarray) -> str:
    """Why a scenario stopped when ``controller`` gave it the forces ``row`` (4,), one not finite.

    Parameters
    ----------
    controller : object
    row : ndarray
        The scenario's four forces (N).

    Returns
    -------
    str
        ``controller 'x' (X) returned a force that is not finite (nan N at FR)``.

    Examples
    --------
    >>> import numpy as np
    >>> nonfinite_force(PassiveController(), np.array([0.0, np.inf, 0.0, 0.0]))
    "controller 'passive' (PassiveController) returned a force that is not finite (inf N at FL)"
    """
    c = int(np.flatnonzero(~np.isfinite(row))[0])
    return (f"controller {controller_label(controller)} returned a force that is not finite"
            f" ({float(row[c])!r} N at {('FR', 'FL', 'RR', 'RL')[c]})")
