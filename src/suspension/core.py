"""The compiled core: the closed loop's physics, once, as numba kernels over named parameter records.

Every model exists once, here, as a numba ``@njit(cache=True)`` function that works on one
scenario ``b`` of a batch (plain loops over the four corners, no allocation):

``plant_rhs``      the 7-DoF car with bump stops and tyre lift-off
``actuator_force`` the force the inner loop applies (clipped state, or clipped desired when ideal)
``actuator_rhs``   Merritt flow with the supply clip and relief, ARC (Lemma 3 robust term with its
                   cap, normalized adaptation with projection) or backstepping, the 2nd-order
                   command filter and the optional valve lag
``pdc_force``      the PDC / LQR / H-inf outer controller and its memberships
``rk4_step``       one RK4 step, desired force held over the step, projection after it
``state_code``     the divergence test
``accumulate``     the streaming metric sums (the one definition of every metric)

The Python API is a thin layer over them: ``model.batch.CarBatch.forces``,
``actuators.hydraulic.HydraulicInnerLoop`` (``force``, ``derivative``, ``signals``, ``project``),
``controllers.pdc.PDCController.__call__`` and ``model.fuzzy.Membership.accel`` call the batch
wrappers at the end of this module, and the engines (``simulation.run``) drive :func:`step_batch`
and :func:`run_fused`. The classes that own the parameters build the records' rows.

This is one file on purpose: numba's on-disk cache keys a compiled function on its own source
file only, so a driver compiled here that called a kernel in another file would be served stale
after that file changed.

Parameters travel as :class:`typing.NamedTuple` records of arrays with a leading batch axis
(:class:`CarRecord`, :class:`ActuatorRecord`, :class:`ControllerRecord`): one batch may mix
vehicles, actuator laws, plant thetas and controllers, and a whole chunk is one compiled call.

Two drivers use them: :func:`step_batch` (steps of every scenario for desired forces computed
by any Python outer controller: the general engine, one step per call, or a block of steps for a
command signal of time alone) and :func:`run_fused` (a block of steps with
the PDC inside, parallel over scenarios: the fast loop; :func:`run_fused_serial` is the same on one
thread, for one scenario, and :func:`fused_driver` picks one). Each driver is compiled on its first
call, for what that run needs: a run of one scenario never compiles the parallel driver. Both
record the same quantities, detect divergence per scenario (:data:`FAIL_NONFINITE`,
:data:`FAIL_BOUND`) and feed the one streaming metric accumulator (:func:`accumulate`), which
``simulation.metrics.metrics_from_signals`` also runs over recorded arrays, so a recorded and a
streamed run share one definition of every metric.

State layout per scenario: plant ``x`` (14) ``[heave, pitch, roll, z_u (4), their rates]``;
inner loop ``s`` (20) ``[F_a (4), F_c (4), F_c' (4), r = theta_hat/theta_nominal (4), x_s (4)]``,
the layout of ``HydraulicInnerLoop`` (``x_s`` is used only with a valve lag; an ideal actuator
uses none of ``s``).

``NUMBA_DISABLE_JIT=1`` runs all of this as plain Python (slow, for debugging); the arithmetic
uses :mod:`math` on scalars so both paths give the same numbers.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import numba as nb
import numpy as np

from suspension.exceptions import ParameterError

__all__ = [
    # records and their builders
    "CarRecord", "ActuatorRecord", "ControllerRecord", "Accumulators", "accumulator_view", "N_ACC",
    "stack_records", "new_accumulators", "initial_state", "NO_FLOOR",
    "CarScenario", "ActuatorScenario", "ControllerScenario", "Command", "CMD_FILTERED", "CMD_PDC", "CMD_SIGNAL", "N_CB",
    "car_scenario", "actuator_scenario",
    "controller_scenario",
    # codes and layouts
    "LAW_ARC", "LAW_BACKSTEPPING", "LAW_IDEAL", "LAWS", "ACTUATOR_DTYPES", "SHAPE_LINEAR", "SHAPE_COSINE",
    "N_PLANT", "N_INNER", "N_OUT", "OUT_ROWS", "CORNER_SIGNALS", "BODY_SIGNALS", "RECORD_ORDER",
    "signal_names",
    "FAIL_OK", "FAIL_NONFINITE", "FAIL_BOUND", "BAD_FIELDS", "N_BAD", "new_bad",
    "MAX_STROKE_M", "MAX_ANGLE_RAD", "MAX_FORCE_FACTOR",
    # kernels
    "plant_rhs", "actuator_force", "actuator_rhs", "project", "pdc_force", "pdc_blend", "desired_force",
    "desired_rate", "stage", "rk4_step",
    "sample", "state_code", "accumulate",
    # drivers
    "step_batch", "run_fused", "run_fused_serial", "fused_driver", "accumulate_signals",
    # batch wrappers (tests, and numpy callers that want one component)
    "plant_rhs_batch", "actuator_rhs_batch", "actuator_force_batch", "project_batch", "pdc_force_batch",
    "membership_batch", "rule_weights_batch", "state_code_batch", "pdc_rate_batch", "actuator_rhs_command_batch",
]

# ---------------------------------------------------------------------------------------- codes
LAW_ARC, LAW_BACKSTEPPING, LAW_IDEAL = 0, 1, 2
LAWS = {"arc": LAW_ARC, "backstepping": LAW_BACKSTEPPING, "ideal": LAW_IDEAL}
SHAPE_LINEAR, SHAPE_COSINE = 0, 1

N_PLANT = 14
N_INNER = 20

# Rows of a stage's corner outputs ``out`` (N_OUT, 4).
O_DEFL, O_DEFL_RATE, O_TYRE, O_BUMP, O_CORNER, O_YSDD, O_ZUDD, O_CONTACT = 0, 1, 2, 3, 4, 5, 6, 7
O_FORCE, O_SPOOL, O_THETA, O_RELACC, O_CMD = 8, 9, 10, 11, 12
N_OUT = 13
OUT_ROWS = ("deflection", "deflection_rate", "tyre_force", "bumpstop_force", "corner_force", "body_accel",
            "wheel_accel", "contact", "force", "spool", "theta_hat", "rel_accel", "command")

# What a step records (engine._record's names, in the rows of a sample).
CORNER_SIGNALS = ("body_accel", "deflection", "deflection_rate", "tyre_deflection", "road", "force",
                  "force_desired", "tyre_load", "bumpstop_force", "wheel_accel", "spool", "force_filtered",
                  "theta_hat")
BODY_SIGNALS = ("heave_accel", "pitch_accel", "roll_accel", "heave", "pitch", "roll")
N_CS, N_BS = len(CORNER_SIGNALS), len(BODY_SIGNALS)
C_BODY_ACCEL, C_DEFL, C_DEFL_RATE, C_TYRE_DEFL, C_ROAD, C_FORCE, C_FORCE_DES, C_TYRE_LOAD = 0, 1, 2, 3, 4, 5, 6, 7
C_BUMP, C_WHEEL_ACCEL, C_SPOOL, C_FORCE_FILT, C_THETA = 8, 9, 10, 11, 12
# engine.simulate records the hydraulic signals only for a hydraulic law, theta_hat only for ARC
_INNER_SIGNALS = {LAW_ARC: ("spool", "force_filtered", "theta_hat"),
                  LAW_BACKSTEPPING: ("spool", "force_filtered"), LAW_IDEAL: ()}
# engine._record's order, for metric names in the order metrics.metrics gives them
RECORD_ORDER = ("body_accel", "deflection", "deflection_rate", "tyre_deflection", "road", "force",
                 "force_desired", "tyre_load", "bumpstop_force", "wheel_accel", "heave_accel", "pitch_accel",
                 "roll_accel", "heave", "pitch", "roll", "spool", "force_filtered", "theta_hat")

# Divergence. A scenario fails at the first sample whose inputs (road, desired force) or whose
# state after the step is non-finite (FAIL_NONFINITE), or whose state is past a physical bound
# (FAIL_BOUND). The bounds are far outside anything the model describes, yet far below overflow,
# so a blow-up is caught early and no healthy run is ever flagged:
# - suspension stroke and tyre deflection (relative, so a road that climbs is fine): a car has
#   ~0.1 m of stroke and a tyre a few cm of deflection; 10 m is two orders past either.
# - pitch and roll: the corner map is a small-angle one; at 1.5 rad (86 deg) the car is on its side.
# - filtered force command F_c: the cylinder cannot exceed its cap; 10x the cap means the outer
#   loop is running away (F_a itself is clipped at the cap after every step).
FAIL_OK, FAIL_NONFINITE, FAIL_BOUND = 0, 1, 2
MAX_STROKE_M = 10.0
MAX_ANGLE_RAD = 1.5
MAX_FORCE_FACTOR = 10.0

# What a driver keeps of a failing scenario (its row of ``bad``), for the failure message.
BAD_FIELDS = ("x (14)", "s (20)", "road (4)", "input")
N_BAD = N_PLANT + N_INNER + 4 + 1

_SQRT2 = math.sqrt(2.0)
# Without lift-off a tyre may pull without limit: a floor no finite state reaches (not -inf, so a
# record holds finite numbers only).
NO_FLOOR = -1e300

# numpy error model: a blow-up gives inf/nan, not an exception (and no zero-division checks)
_jit = nb.njit(cache=True, error_model="numpy")
_jit_inner = nb.njit(cache=True, error_model="numpy", no_cpython_wrapper=True, no_cfunc_wrapper=True)  # not for Python
# The components allocate nothing, so they are compiled without numba's reference counting: with
# it, every array argument of every call costs an atomic increment and decrement, which took more
# time than the physics. Their callers (drivers, batch wrappers) own all arrays.
# Every kernel is compiled once, as itself (numba's default ``inline="never"``): LLVM still inlines
# the small ones into their callers. Inlining at numba's IR level (``inline="always"``) made every
# caller type and lower a private copy of each callee, and the parallel driver run its parfor passes
# over all of it: twice the compile time of a first run for the same numbers.
# A kernel is called with non-literal flags only (``np.bool_(True)``, not ``True``): numba compiles
# a separate copy of a callee for each literal argument value. Kernels are called from compiled
# code only, so they get no Python wrapper (whose argument unboxing was a fifth of the code).
_kernel = nb.njit(cache=True, error_model="numpy", _nrt=False, no_cpython_wrapper=True, no_cfunc_wrapper=True)
# The models, the stage and the RK4 step are inlined by LLVM into their one hot caller
# (``forceinline``: LLVM's alwaysinline; numba still types and lowers each once): as calls they
# passed ~100 scalars each (the scenario records by value), four times per step. Each is called at
# one place in the drivers' step (stage, rk4_step), so inlining copies nothing.
_leaf = nb.njit(cache=True, error_model="numpy", _nrt=False, no_cpython_wrapper=True, no_cfunc_wrapper=True,
                forceinline=True)


# ======================================================================================= records
class CarRecord(NamedTuple):
    """Vehicle parameters of a batch, leading axis the scenario (built by :func:`car_record`)."""

    T: np.ndarray  #: (N,4,3) corner map, y_s = T @ [z, theta, phi]
    inv_body_inertia: np.ndarray  #: (N,3) 1 / [m, Iyy, Ixx]
    inv_unsprung_mass: np.ndarray  #: (N,4)
    k_s: np.ndarray  #: (N,4) suspension stiffness
    c_s: np.ndarray  #: (N,4) suspension damping
    k_t: np.ndarray  #: (N,4) tyre stiffness
    rattle_limit: np.ndarray  #: (N,) |deflection| where the bump stop is touched
    k_bumpstop: np.ndarray  #: (N,) 0 when the stops are off
    c_bumpstop: np.ndarray  #: (N,) 0 when the stops are off
    tyre_floor: np.ndarray  #: (N,4) -static load with lift-off, a huge negative number without
    static_tyre_load: np.ndarray  #: (N,4)


class ActuatorRecord(NamedTuple):
    """Actuator and inner-loop (ARC / backstepping / ideal) parameters, one entry per scenario."""

    law: np.ndarray  #: (N,) int: LAW_ARC, LAW_BACKSTEPPING, LAW_IDEAL
    q1: np.ndarray
    q2: np.ndarray
    theta: np.ndarray  #: the plant's true theta
    theta_nominal: np.ndarray
    theta_min: np.ndarray
    theta_max: np.ndarray
    r_min: np.ndarray  #: theta_min / theta_nominal (normalized adaptation bounds)
    r_max: np.ndarray
    kf: np.ndarray
    supply_pressure: np.ndarray
    piston_area: np.ndarray
    spool_limit: np.ndarray
    force_cap: np.ndarray  #: relief cap of F_a (hydraulic) or the clip of an ideal actuator
    filter_wc: np.ndarray  #: command filter natural frequency (rad/s)
    c1: np.ndarray
    eta: np.ndarray
    eps1: np.ndarray
    force_ref: np.ndarray
    robust_gain_max: np.ndarray
    valve_tau: np.ndarray  #: servo-valve time constant; 0 = no lag state
    continuous: np.ndarray  #: (N,) bool: the outer law is evaluated at every RK4 stage (run_fused)


ACTUATOR_DTYPES = {"law": np.int64, "continuous": np.bool_}
"""The non-float fields of :class:`ActuatorRecord` (for :func:`stack_records`)."""


class ControllerRecord(NamedTuple):
    """Gain sets of PDC-form controllers (PDC, H-inf, LQR, passive) and which one each scenario uses."""

    gains: np.ndarray  #: (G,R,4,ND) per set, rules padded to R, design states padded to ND
    rules: np.ndarray  #: (G,R,4) premise lambda per rule and corner
    n_rules: np.ndarray  #: (G,) int; 1 = plain state feedback (no memberships)
    road_in_state: np.ndarray  #: (G,) bool: design state is [x, road under each corner] (18)
    mem_low: np.ndarray  #: (G,)
    mem_high: np.ndarray  #: (G,)
    mem_shape: np.ndarray  #: (G,) int: SHAPE_LINEAR, SHAPE_COSINE
    force_limit: np.ndarray  #: (G,) saturation of the desired force
    index: np.ndarray  #: (N,) int: the gain set of each scenario


class Accumulators(NamedTuple):
    """Named views of the streaming metric sums (:func:`accumulator_view`); named metrics:
    :func:`suspension.simulation.metrics.metric_dicts`.

    The kernels keep the sums in one flat array ``acc`` (N, N_ACC) (a tuple of arrays would be
    reference-counted at every sample) plus the Wk filter states ``wk`` (N, 5*S*2).
    """

    count: np.ndarray  #: (N,) samples accumulated
    sq_corner: np.ndarray  #: (N,13,4) sum of squares of every CORNER_SIGNALS channel
    peak_corner: np.ndarray  #: (N,13,4) max |.|
    sq_body: np.ndarray  #: (N,6)
    peak_body: np.ndarray  #: (N,6)
    dyn_tyre_sq: np.ndarray  #: (N,4) sum of (tyre load - static)^2
    off_ground: np.ndarray  #: (N,4) samples with tyre load <= 0
    contacts: np.ndarray  #: (N,4) rising edges of |deflection| > rattle limit
    energy: np.ndarray  #: (N,4) sum |F v_rel| (times dt at the end)
    wk_sq: np.ndarray  #: (N,5) sum aw^2 of the Wk-weighted body accel (4 corners, heave)
    wk_4: np.ndarray  #: (N,5) sum aw^4
    prev_on: np.ndarray  #: (N,4) 1.0: in bump-stop contact at the previous sample
    peak_dyn_tyre: np.ndarray  #: (N,4) max |tyre load - static|
    wk_state: np.ndarray  #: (N,5,S,2) SOS filter states


# Columns of the flat accumulator array (counts are exact in float64 below 2**53 samples).
A_COUNT = 0
A_SQ_C = 1
A_PK_C = A_SQ_C + N_CS * 4
A_SQ_B = A_PK_C + N_CS * 4
A_PK_B = A_SQ_B + N_BS
A_DYN = A_PK_B + N_BS
A_OFF = A_DYN + 4
A_CONTACTS = A_OFF + 4
A_ENERGY = A_CONTACTS + 4
A_WK_SQ = A_ENERGY + 4
A_WK_4 = A_WK_SQ + 5
A_PREV_ON = A_WK_4 + 5
A_PK_DYN = A_PREV_ON + 4
N_ACC = A_PK_DYN + 4


# ----------------------------------------------------------------------------- record stacking
# The owners of the parameters build the records' rows: ``model.batch.CarBatch.record``,
# ``actuators.base.actuator_record`` (each inner loop's ``kernel_fields``) and
# ``controllers.pdc.controller_record`` (each controller's ``kernel_fields``).

def stack_records(cls: type, rows: Sequence[tuple], dtypes: Mapping[str, Any] | None = None) -> Any:
    """The record ``cls`` (a NamedTuple of arrays) of one row of fields per scenario, stacked on a
    leading batch axis; ``dtypes`` maps a field to its dtype (default float64).

    Raises
    ------
    ParameterError
        No rows (an empty batch).
    """
    if not rows:
        raise ParameterError(f"{cls.__name__}: an empty batch")
    dtypes = dtypes or {}
    cols = zip(*rows, strict=True)
    return cls(*(np.ascontiguousarray(np.array(col, dtype=dtypes.get(name, np.float64)))
                 for name, col in zip(cls._fields, cols, strict=True)))


def initial_state(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Plant (N,14) and inner-loop (N,20) states at rest: zero, theta_hat at its nominal value."""
    s = np.zeros((n, N_INNER))
    s[:, 12:16] = 1.0
    return np.zeros((n, N_PLANT)), s


def new_accumulators(n: int, sos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Empty streaming metric sums ``acc`` (N, N_ACC) and Wk filter states ``wk`` (N, 5*S*2) (the
    5 filters of 4 corners and heave, S sections of 2 states; flat, as the kernel indexes them) for
    ``n`` scenarios and the Wk filter ``sos`` (S,6)."""
    return np.zeros((n, N_ACC)), np.zeros((n, 5 * sos.shape[0] * 2))


def new_bad(n: int) -> np.ndarray:
    """The (N, N_BAD) buffer the drivers fill for a failing scenario (see :func:`step_batch`)."""
    return np.full((n, N_BAD), np.nan)


def accumulator_view(acc: np.ndarray, wk: np.ndarray) -> Accumulators:
    """Named views of the flat sums (no copy)."""
    n = acc.shape[0]
    return Accumulators(acc[:, A_COUNT], acc[:, A_SQ_C:A_PK_C].reshape(n, N_CS, 4),
                        acc[:, A_PK_C:A_SQ_B].reshape(n, N_CS, 4), acc[:, A_SQ_B:A_PK_B], acc[:, A_PK_B:A_DYN],
                        acc[:, A_DYN:A_OFF], acc[:, A_OFF:A_CONTACTS], acc[:, A_CONTACTS:A_ENERGY],
                        acc[:, A_ENERGY:A_WK_SQ], acc[:, A_WK_SQ:A_WK_4], acc[:, A_WK_4:A_PREV_ON],
                        acc[:, A_PREV_ON:A_PK_DYN], acc[:, A_PK_DYN:N_ACC], wk.reshape(n, 5, -1, 2))


def signal_names(law: int) -> tuple[str, ...]:
    """The signals engine.simulate records for an inner loop of ``law`` (corner ones, then body)."""
    inner = _INNER_SIGNALS[int(law)]
    return tuple(n for n in CORNER_SIGNALS if n not in ("spool", "force_filtered", "theta_hat") or n in inner) \
        + BODY_SIGNALS


# =========================================================================== per-scenario views
# The kernels take one scenario's parameters as NamedTuples of scalars (and tuples of scalars),
# extracted from the records once per scenario per call: numba passes them by value, while an
# array pulled out of a record inside the hot loop is reference-counted at every use.

class CarScenario(NamedTuple):
    """One scenario's vehicle (:func:`car_scenario`): the fields of :class:`CarRecord` at ``b``."""

    T: tuple  #: 4 rows of 3
    inv_body_inertia: tuple  #: 3
    inv_unsprung_mass: tuple  #: 4
    k_s: tuple
    c_s: tuple
    k_t: tuple
    rattle_limit: float
    k_bumpstop: float
    c_bumpstop: float
    tyre_floor: tuple
    static_tyre_load: tuple


class ActuatorScenario(NamedTuple):
    """One scenario's actuator and inner loop (:func:`actuator_scenario`), fields of :class:`ActuatorRecord`."""

    law: int
    q1: float
    q2: float
    theta: float
    theta_nominal: float
    theta_min: float
    theta_max: float
    r_min: float
    r_max: float
    kf: float
    supply_pressure: float
    piston_area: float
    spool_limit: float
    force_cap: float
    filter_wc: float
    c1: float
    eta: float
    eps1: float
    force_ref: float
    robust_gain_max: float
    valve_tau: float
    continuous: bool


class ControllerScenario(NamedTuple):
    """One gain set's scalars (:func:`controller_scenario`); its gains and rules stay arrays."""

    n_rules: int
    road_in_state: bool
    mem_low: float
    mem_high: float
    mem_shape: int
    force_limit: float


@_leaf
def _row4(a, b):
    return (a[b, 0], a[b, 1], a[b, 2], a[b, 3])


@_kernel
def car_scenario(car, b):
    """The :class:`CarScenario` of scenario ``b`` of a :class:`CarRecord`."""
    T = car.T
    return CarScenario(((T[b, 0, 0], T[b, 0, 1], T[b, 0, 2]), (T[b, 1, 0], T[b, 1, 1], T[b, 1, 2]),
                        (T[b, 2, 0], T[b, 2, 1], T[b, 2, 2]), (T[b, 3, 0], T[b, 3, 1], T[b, 3, 2])),
                       (car.inv_body_inertia[b, 0], car.inv_body_inertia[b, 1], car.inv_body_inertia[b, 2]),
                       _row4(car.inv_unsprung_mass, b), _row4(car.k_s, b), _row4(car.c_s, b), _row4(car.k_t, b),
                       car.rattle_limit[b], car.k_bumpstop[b], car.c_bumpstop[b], _row4(car.tyre_floor, b),
                       _row4(car.static_tyre_load, b))


@_kernel
def actuator_scenario(act, b):
    """The :class:`ActuatorScenario` of scenario ``b`` of an :class:`ActuatorRecord`."""
    return ActuatorScenario(act.law[b], act.q1[b], act.q2[b], act.theta[b], act.theta_nominal[b], act.theta_min[b],
                            act.theta_max[b], act.r_min[b], act.r_max[b], act.kf[b], act.supply_pressure[b],
                            act.piston_area[b], act.spool_limit[b], act.force_cap[b], act.filter_wc[b], act.c1[b],
                            act.eta[b], act.eps1[b], act.force_ref[b], act.robust_gain_max[b], act.valve_tau[b],
                            act.continuous[b])


@_kernel
def controller_scenario(ctrl, g):
    """The :class:`ControllerScenario` of gain set ``g`` (a scenario's set is ``ctrl.index[b]``)."""
    return ControllerScenario(ctrl.n_rules[g], ctrl.road_in_state[g], ctrl.mem_low[g], ctrl.mem_high[g],
                              ctrl.mem_shape[g], ctrl.force_limit[g])


# ======================================================================================= kernels
# Hot-path rule: no array views and no tuples of arrays inside a step (numba reference-counts each
# with an atomic operation, which cost more than the physics). Components exchange their corner
# quantities through documented rows of one ``out`` (N_OUT,4) array, and derivatives go to a row
# of a caller's 2-D array.

@_leaf
def _sign(v: float) -> float:
    # np.sign: 0 at 0, nan at nan
    if v > 0.0:
        return 1.0
    if v < 0.0:
        return -1.0
    return v * 0.0


@_leaf
def _clip(v: float, lo: float, hi: float) -> float:
    # np.clip = minimum(maximum(v, lo), hi), nan passes
    if v < lo:
        v = lo
    if v > hi:
        v = hi
    return v


@_leaf
def plant_rhs(x, y0, cp, dx, row, out):
    """Car derivatives and corner outputs of one scenario (engine.CarBatch.forces, one row).

    Parameters
    ----------
    x : (14,) plant state; y0 : (4,) road under each corner; cp : CarScenario.
    dx : (M,14), row ``row`` written: the state derivative.
    out : (N_OUT,4); reads the actual actuator force from row O_FORCE; writes rows O_DEFL,
        O_DEFL_RATE, O_TYRE (dynamic tyre force, floored), O_BUMP, O_CORNER (force on the body,
        up positive), O_YSDD (sprung corner accel), O_ZUDD, O_CONTACT (1.0 in bump-stop contact),
        O_RELACC (y_s'' - y_u'').
    """
    T = cp.T
    lim = cp.rattle_limit
    kbs = cp.k_bumpstop
    cbs = cp.c_bumpstop
    q0 = 0.0
    q1 = 0.0
    q2 = 0.0
    for i in range(4):
        Ti = T[i]
        ys = Ti[0] * x[0] + Ti[1] * x[1] + Ti[2] * x[2]
        ysd = Ti[0] * x[7] + Ti[1] * x[8] + Ti[2] * x[9]
        d = ys - x[3 + i]
        dd = ysd - x[10 + i]
        over = abs(d) - lim
        fbs = 0.0
        contact = over > 0.0
        if contact:
            fbs = -kbs * _sign(d) * over - cbs * dd
        fc = -cp.k_s[i] * d - cp.c_s[i] * dd + out[O_FORCE, i] + fbs
        ft = max(cp.k_t[i] * (y0[i] - x[3 + i]), cp.tyre_floor[i])
        out[O_DEFL, i] = d
        out[O_DEFL_RATE, i] = dd
        out[O_TYRE, i] = ft
        out[O_BUMP, i] = fbs
        out[O_CORNER, i] = fc
        out[O_CONTACT, i] = 1.0 if contact else 0.0
        q0 += Ti[0] * fc
        q1 += Ti[1] * fc
        q2 += Ti[2] * fc
    for k in range(7):
        dx[row, k] = x[7 + k]
    a0 = q0 * cp.inv_body_inertia[0]
    a1 = q1 * cp.inv_body_inertia[1]
    a2 = q2 * cp.inv_body_inertia[2]
    dx[row, 7] = a0
    dx[row, 8] = a1
    dx[row, 9] = a2
    for i in range(4):
        Ti = T[i]
        zudd = (out[O_TYRE, i] - out[O_CORNER, i]) * cp.inv_unsprung_mass[i]
        dx[row, 10 + i] = zudd
        ysdd = Ti[0] * a0 + Ti[1] * a1 + Ti[2] * a2
        out[O_ZUDD, i] = zudd
        out[O_YSDD, i] = ysdd
        out[O_RELACC, i] = ysdd - zudd


@_leaf
def actuator_force(s, u_des, ap, out):
    """Row O_FORCE of ``out``: the force the inner loop applies, clipped F_a (hydraulic) or the
    clipped desired force ``u_des`` (ideal)."""
    cap = ap.force_cap
    if ap.law == LAW_IDEAL:
        for i in range(4):
            out[O_FORCE, i] = _clip(u_des[i], -cap, cap)
    else:
        for i in range(4):
            out[O_FORCE, i] = _clip(s[i], -cap, cap)


@_leaf
def actuator_rhs(s, u_des, ap, ds, row, out, cont, ucmd):
    """Inner-loop state derivative of one scenario (HydraulicInnerLoop.derivative and .signals).

    Parameters
    ----------
    s : (20,) inner state; u_des : (4,) desired force (held); ap : ActuatorScenario.
    ds : (M,20), row ``row`` written: the derivative (all zero for the ideal actuator, zero lag
        entries without a lag).
    out : (N_OUT,4); reads rows O_DEFL_RATE and O_RELACC (y_s - y_u rate and acceleration);
        writes O_SPOOL (the spool position the flow uses: the lag state, or the command) and
        O_THETA (theta_hat of the carried state, unclipped: ARC's recorded signal).
    """
    law = ap.law
    if law == LAW_IDEAL:
        for k in range(N_INNER):
            ds[row, k] = 0.0
        for i in range(4):
            out[O_SPOOL, i] = 0.0
            out[O_THETA, i] = 0.0
            out[O_CMD, i] = 0.0
        return
    arc = law == LAW_ARC
    q1 = ap.q1
    q2 = ap.q2
    thn = ap.theta_nominal
    thm = ap.theta_min
    thM = ap.theta_max
    rmin = ap.r_min
    rmax = ap.r_max
    kf = ap.kf
    ps = ap.supply_pressure
    area = ap.piston_area
    xmax = ap.spool_limit
    cap = ap.force_cap
    wc = ap.filter_wc
    tau = ap.valve_tau
    lag = tau > 0.0
    for i in range(4):
        fa = s[i]
        if cont:  # the outer law itself and its exact derivative
            fc = ucmd[0, i]
            fcd = ucmd[1, i]
        else:  # the command filter's states
            fc = s[4 + i]
            fcd = s[8 + i]
        out[O_CMD, i] = fc
        v = out[O_DEFL_RATE, i]
        a = out[O_RELACC, i]
        z = fa - fc
        r = _clip(s[12 + i], rmin, rmax) if arc else 1.0
        thh = r * thn
        phi = (fcd - ap.c1 * z - kf * a) / thh  # desired -q1 v + q2 g
        g = (phi + q1 * v) / q2
        if arc:
            # Lemma 3's gain on Z as the force loop sees it at theta_M, capped for the time step
            k_s = thM * (thM - thm) ** 2 * phi ** 2 / (4 * ap.eps1 * thm)
            g = g + -z * min(k_s, ap.robust_gain_max) / (thM * q2)
        head = ps - _sign(g) * fa / area
        xc = _clip(g / math.sqrt(max(head, 1e-3 * ps)), -xmax, xmax)
        xs = s[16 + i] if lag else xc
        head2 = max(ps - _sign(xs) * fa / area, 0.0)  # the valve cannot push past supply
        fad = ap.theta * (-q1 * v + q2 * xs * math.sqrt(head2)) + kf * a
        if (fa >= cap and fad > 0.0) or (fa <= -cap and fad < 0.0):  # relief valve
            fad = 0.0
        ds[row, i] = fad
        if cont:
            ds[row, 4 + i] = 0.0
            ds[row, 8 + i] = 0.0
        else:
            ds[row, 4 + i] = fcd
            ds[row, 8 + i] = wc * wc * (u_des[i] - fc) - _SQRT2 * wc * fcd
        if arc:
            fr = ap.force_ref
            rate = ap.eta * (z / fr) * (thn * phi / fr)
            if (r >= rmax and rate > 0.0) or (r <= rmin and rate < 0.0):  # projection
                rate = 0.0
            ds[row, 12 + i] = rate
            out[O_THETA, i] = s[12 + i] * thn  # the carried state, unclipped (as recorded)
        else:
            ds[row, 12 + i] = 0.0
            out[O_THETA, i] = thn
        ds[row, 16 + i] = (xc - xs) / tau if lag else 0.0
        out[O_SPOOL, i] = xs


@_kernel
def project(s, ap):
    """After a step: theta_hat back into its bounds and F_a at the relief cap (RK4 stages overshoot)."""
    if ap.law == LAW_IDEAL:
        return
    cap = ap.force_cap
    for i in range(4):
        s[12 + i] = _clip(s[12 + i], ap.r_min, ap.r_max)
        s[i] = _clip(s[i], -cap, cap)


@_leaf
def _membership(h, low, high, shape):
    sc = _clip((abs(h) - low) / (high - low), 0.0, 1.0)
    if shape == SHAPE_LINEAR:
        return 1.0 - sc
    return 0.5 * (1.0 + math.cos(math.pi * sc))


@_leaf
def _rule_weight(rules, r, m):
    # h_r = prod_i M_{lambda_ri}(h_i), M_1 = m_i, M_0 = 1 - m_i
    w = 1.0
    for i in range(4):
        lam = rules[r, i]
        w *= lam * m[i] + (1.0 - lam) * (1.0 - m[i])
    return w


@_kernel
def pdc_force(x, y0, cp, cs, gains, rules, u):
    """Desired force ``u`` (4,): ``sat(sum_j h_j K_j x_d)`` (PDCController.__call__, one scenario).

    ``cs`` is the gain set's :class:`ControllerScenario`, ``gains`` (R,4,ND) and ``rules`` (R,4)
    its arrays. ``x_d = [x, y0]`` when the design includes the road. One rule is plain state
    feedback (no memberships). The premise is each corner's deflection through ``cp.T``.
    """
    nr = cs.n_rules
    for c in range(4):
        u[c] = 0.0
    m = (1.0, 1.0, 1.0, 1.0)  # memberships M1 per corner (unused with one rule)
    if nr > 1:
        T = cp.T
        lo = cs.mem_low
        hi = cs.mem_high
        sh = cs.mem_shape
        m = (_membership(T[0][0] * x[0] + T[0][1] * x[1] + T[0][2] * x[2] - x[3], lo, hi, sh),
             _membership(T[1][0] * x[0] + T[1][1] * x[1] + T[1][2] * x[2] - x[4], lo, hi, sh),
             _membership(T[2][0] * x[0] + T[2][1] * x[1] + T[2][2] * x[2] - x[5], lo, hi, sh),
             _membership(T[3][0] * x[0] + T[3][1] * x[1] + T[3][2] * x[2] - x[6], lo, hi, sh))
    for r in range(nr):
        w = _rule_weight(rules, r, m) if nr > 1 else 1.0
        # the four corners' sums side by side: four independent chains for the CPU (each sum still
        # runs over k in order, so the numbers are those of one corner at a time)
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        a3 = 0.0
        for k in range(N_PLANT):
            xk = x[k]
            a0 += gains[r, 0, k] * xk
            a1 += gains[r, 1, k] * xk
            a2 += gains[r, 2, k] * xk
            a3 += gains[r, 3, k] * xk
        if cs.road_in_state:
            for k in range(4):
                yk = y0[k]
                a0 += gains[r, 0, N_PLANT + k] * yk
                a1 += gains[r, 1, N_PLANT + k] * yk
                a2 += gains[r, 2, N_PLANT + k] * yk
                a3 += gains[r, 3, N_PLANT + k] * yk
        if nr > 1:
            u[0] += w * a0
            u[1] += w * a1
            u[2] += w * a2
            u[3] += w * a3
        else:
            u[0] = a0
            u[1] = a1
            u[2] = a2
            u[3] = a3
    fmax = cs.force_limit
    for c in range(4):
        u[c] = _clip(u[c], -fmax, fmax)


CMD_FILTERED, CMD_PDC, CMD_SIGNAL = 0, 1, 2
"""Command paths of :class:`Command`: the sampled force held over the step through the command
filter; the PDC law evaluated at every stage; a command signal of time (a Python controller that
gives its rate) evaluated at each stage's time, force and rate."""


class Command(NamedTuple):
    """How the outer loop's force reaches the inner loop at each stage (:func:`stage`): the mode,
    its scalars and one scratch array ``buf`` (N_CB, 18) of one scenario, owned by the driver
    (one array, not several: each array argument of a compiled call is a struct of seven words)."""

    mode: int  #: CMD_FILTERED, CMD_PDC or CMD_SIGNAL
    nd: int  #: design state length, 14 or 18 (x_d = [x, road])
    fmax: float  #: saturation of the desired force
    dt: float  #: the step
    buf: np.ndarray  #: rows CB_U.. (see below)


# Rows of Command.buf: F_d (saturated), F_d', the unsaturated K x_d at the current stage (CB_U + 0..2);
# the blended gain sum_j h_j K_j (CB_KB + corner); the blend's rate sum_j h_j' K_j (CB_KD + corner);
# q = sum_j h_j' K_j x_d held over the step (CB_Q); the road's velocity at each stage (CB_YD + stage);
# a command signal's force and rate at t, t + dt/2, t + dt (CB_HELD + 2 j, CB_HELD + 2 j + 1).
CB_U, CB_KB, CB_KD, CB_Q, CB_YD, CB_HELD = 0, 3, 7, 11, 12, 16
N_CB = 22


@_leaf
def _membership_slope(h, low, high, shape):
    # dM1/dh: zero outside the transition band (where M1 is flat at 1 or 0)
    raw = (abs(h) - low) / (high - low)
    if raw <= 0.0 or raw >= 1.0:
        return 0.0
    sgn = _sign(h) / (high - low)
    if shape == SHAPE_LINEAR:
        return -sgn
    return -0.5 * math.pi * math.sin(math.pi * raw) * sgn


@_kernel
def pdc_blend(x, y0, cp, cs, gains, rules, cmd, u):
    """At a sample: the blended gain ``sum_j h_j K_j`` (rows CB_KB of ``cmd.buf``), the blend's rate
    term ``q = sum_j h_j' K_j x_d`` (row CB_Q) (``h_j'`` from each corner's deflection rate through the
    membership's slope), and ``u = sat(K x_d)``, the desired force at the sample."""
    nr = cs.n_rules
    nd = cmd.nd
    kb = cmd.buf[CB_KB:CB_KB + 4]
    for c in range(4):
        cmd.buf[CB_Q, c] = 0.0
    if nr == 1:
        for c in range(4):
            for k in range(nd):
                kb[c, k] = gains[0, c, k]
    else:
        T = cp.T
        lo = cs.mem_low
        hi = cs.mem_high
        sh = cs.mem_shape
        d0 = T[0][0] * x[0] + T[0][1] * x[1] + T[0][2] * x[2] - x[3]
        d1 = T[1][0] * x[0] + T[1][1] * x[1] + T[1][2] * x[2] - x[4]
        d2 = T[2][0] * x[0] + T[2][1] * x[1] + T[2][2] * x[2] - x[5]
        d3 = T[3][0] * x[0] + T[3][1] * x[1] + T[3][2] * x[2] - x[6]
        m = (_membership(d0, lo, hi, sh), _membership(d1, lo, hi, sh), _membership(d2, lo, hi, sh),
             _membership(d3, lo, hi, sh))
        # dm_i/dt = M1'(d_i) d_i'
        r0 = T[0][0] * x[7] + T[0][1] * x[8] + T[0][2] * x[9] - x[10]
        r1 = T[1][0] * x[7] + T[1][1] * x[8] + T[1][2] * x[9] - x[11]
        r2 = T[2][0] * x[7] + T[2][1] * x[8] + T[2][2] * x[9] - x[12]
        r3 = T[3][0] * x[7] + T[3][1] * x[8] + T[3][2] * x[9] - x[13]
        md = (_membership_slope(d0, lo, hi, sh) * r0, _membership_slope(d1, lo, hi, sh) * r1,
              _membership_slope(d2, lo, hi, sh) * r2, _membership_slope(d3, lo, hi, sh) * r3)
        moving = md[0] != 0.0 or md[1] != 0.0 or md[2] != 0.0 or md[3] != 0.0
        kd = cmd.buf[CB_KD:CB_KD + 4]
        for c in range(4):
            for k in range(nd):
                kb[c, k] = 0.0
                kd[c, k] = 0.0
        for r in range(nr):
            w = _rule_weight(rules, r, m)
            if moving:
                # h_r' = sum_i (2 lambda_ri - 1) m_i' prod_{k != i} L_rk
                wd = 0.0
                for i in range(4):
                    p = (2.0 * rules[r, i] - 1.0) * md[i]
                    for k in range(4):
                        if k != i:
                            lam = rules[r, k]
                            p *= lam * m[k] + (1.0 - lam) * (1.0 - m[k])
                    wd += p
                if w == 0.0 and wd == 0.0:
                    continue
                for c in range(4):  # one pass over the gains for both sums
                    for k in range(nd):
                        g = gains[r, c, k]
                        kb[c, k] += w * g
                        kd[c, k] += wd * g
            elif w != 0.0:  # a corner outside its transition band zeroes half the rules: skip them
                for c in range(4):
                    for k in range(nd):
                        kb[c, k] += w * gains[r, c, k]
        if moving:  # q = (sum_j h_j' K_j) x_d
            for c in range(4):
                a = 0.0
                for k in range(N_PLANT):
                    a += kd[c, k] * x[k]
                if nd > N_PLANT:
                    for k in range(4):
                        a += kd[c, N_PLANT + k] * y0[k]
                cmd.buf[CB_Q, c] = a
    desired_force(x, y0, cmd)
    for c in range(4):
        u[c] = cmd.buf[CB_U, c]


@_leaf
def desired_force(x, y0, cmd):
    """Rows CB_U and CB_U + 2 of ``cmd.buf``: ``sat(K x_d)`` and ``K x_d`` at state ``x``, road ``y0``."""
    kb = cmd.buf[CB_KB:CB_KB + 4]
    a0 = 0.0
    a1 = 0.0
    a2 = 0.0
    a3 = 0.0
    for k in range(N_PLANT):
        xk = x[k]
        a0 += kb[0, k] * xk
        a1 += kb[1, k] * xk
        a2 += kb[2, k] * xk
        a3 += kb[3, k] * xk
    if cmd.nd > N_PLANT:
        for k in range(4):
            yk = y0[k]
            a0 += kb[0, N_PLANT + k] * yk
            a1 += kb[1, N_PLANT + k] * yk
            a2 += kb[2, N_PLANT + k] * yk
            a3 += kb[3, N_PLANT + k] * yk
    fmax = cmd.fmax
    cmd.buf[CB_U + 2, 0] = a0
    cmd.buf[CB_U + 2, 1] = a1
    cmd.buf[CB_U + 2, 2] = a2
    cmd.buf[CB_U + 2, 3] = a3
    cmd.buf[CB_U, 0] = _clip(a0, -fmax, fmax)
    cmd.buf[CB_U, 1] = _clip(a1, -fmax, fmax)
    cmd.buf[CB_U, 2] = _clip(a2, -fmax, fmax)
    cmd.buf[CB_U, 3] = _clip(a3, -fmax, fmax)


@_leaf
def desired_rate(kx, row, cmd, yd):
    """Row CB_U + 1 of ``cmd.buf``: ``F_d' = K x_d' + q`` with ``x_d' = [kx[row], yd]``, 0 where saturated."""
    kb = cmd.buf[CB_KB:CB_KB + 4]
    fmax = cmd.fmax
    # four corners side by side (independent chains), as desired_force
    a0 = cmd.buf[CB_Q, 0]
    a1 = cmd.buf[CB_Q, 1]
    a2 = cmd.buf[CB_Q, 2]
    a3 = cmd.buf[CB_Q, 3]
    for k in range(N_PLANT):
        v = kx[row, k]
        a0 += kb[0, k] * v
        a1 += kb[1, k] * v
        a2 += kb[2, k] * v
        a3 += kb[3, k] * v
    if cmd.nd > N_PLANT:
        for k in range(4):
            v = yd[k]
            a0 += kb[0, N_PLANT + k] * v
            a1 += kb[1, N_PLANT + k] * v
            a2 += kb[2, N_PLANT + k] * v
            a3 += kb[3, N_PLANT + k] * v
    cmd.buf[CB_U + 1, 0] = 0.0 if abs(cmd.buf[CB_U + 2, 0]) > fmax else a0
    cmd.buf[CB_U + 1, 1] = 0.0 if abs(cmd.buf[CB_U + 2, 1]) > fmax else a1
    cmd.buf[CB_U + 1, 2] = 0.0 if abs(cmd.buf[CB_U + 2, 2]) > fmax else a2
    cmd.buf[CB_U + 1, 3] = 0.0 if abs(cmd.buf[CB_U + 2, 3]) > fmax else a3


@_leaf
def stage(x, s, u_des, y0, cp, ap, kx, ks, row, out, cmd):
    """One right-hand-side evaluation of the closed loop: derivatives to ``kx[row]`` (14) and
    ``ks[row]`` (20), corner quantities to ``out``.

    ``cmd`` is a :class:`Command`: with ``CMD_PDC``, the outer law ``F_d = sat(K x_d)`` is
    evaluated here at the stage's own state and road (``K``: the gain blended at the sample), and
    ``F_d' = K x_d' + q`` from the plant's derivative at this stage (``q``: the blend's own rate,
    held over the step): the inner loop tracks the force the outer loop asks for, with ARC's model
    compensation on its exact derivative. With ``CMD_SIGNAL`` the force and rate of a command signal
    at the stage's time are used as they are. With ``CMD_FILTERED`` the desired
    force ``u_des`` is held over the step and reaches the inner loop through the command filter.
    """
    # Each model is called at one place (every call site is a copy of the callee in the compiled
    # code), with a flag, not a literal, for the command path (see _kernel).
    cont = cmd.mode != CMD_FILTERED  # the inner loop follows F_d and its rate (rows CB_U, CB_U + 1)
    if cmd.mode == CMD_SIGNAL:
        j = 0 if row == 0 else (2 if row == 3 else 1)  # the stage's time: t, t + dt/2, t + dt
        for c in range(4):
            cmd.buf[CB_U, c] = cmd.buf[CB_HELD + 2 * j, c]
            cmd.buf[CB_U + 1, c] = cmd.buf[CB_HELD + 2 * j + 1, c]
    elif cmd.mode == CMD_PDC:
        desired_force(x, y0, cmd)
    u = cmd.buf[CB_U] if cont else u_des
    actuator_force(s, u, ap, out)
    plant_rhs(x, y0, cp, kx, row, out)
    if cmd.mode == CMD_PDC:
        desired_rate(kx, row, cmd, cmd.buf[CB_YD + row])
    actuator_rhs(s, u, ap, ks, row, out, cont, cmd.buf)


@_leaf
def rk4_step(x, s, u_des, y0, y0h, y01, dt, cp, ap, kx, ks, xt, st, out1, out, x_new, s_new, advance, cmd):
    """One RK4 step of one scenario with ``u_des`` held (zero-order hold) over it.

    ``y0, y0h, y01`` are the road at t, t + dt/2, t + dt. Scratch: ``kx`` (4,14), ``ks`` (4,20)
    stage derivatives, ``xt``, ``st`` stage states, ``out`` (N_OUT,4). Writes the first stage's
    outputs to ``out1`` and derivative to ``kx[0]`` (what the sample at t records) and, when
    ``advance``, the state at t + dt, projected, to ``x_new``/``s_new`` (``x``, ``s`` are not
    touched: the caller accepts the new state after checking it). ``cmd``: the :class:`Command`
    (continuous outer law, see :func:`stage`), its ``yd`` the road velocity at t, t + dt/2 (twice),
    t + dt, one row per stage.
    """
    # the inner states that move: none (ideal), 16, or 20 with the valve lag; the rest stay put
    ns = 0 if ap.law == LAW_IDEAL else (N_INNER if ap.valve_tau > 0.0 else N_INNER - 4)
    for k in range(N_PLANT):
        xt[k] = x[k]
    for k in range(N_INNER):
        st[k] = s[k]
    # one call site of stage for the four stages (each site is a copy of it in the compiled code)
    for j in range(4 if advance else 1):
        if j > 0:
            h = dt if j == 3 else 0.5 * dt
            for k in range(N_PLANT):
                xt[k] = x[k] + h * kx[j - 1, k]
            for k in range(ns):
                st[k] = s[k] + h * ks[j - 1, k]
        stage(xt, st, u_des, y0 if j == 0 else (y01 if j == 3 else y0h), cp, ap, kx, ks, j, out1 if j == 0 else out,
              cmd)
    if not advance:
        return
    for k in range(N_INNER):
        s_new[k] = s[k]
    w = dt / 6.0
    for k in range(N_PLANT):
        x_new[k] = x[k] + w * (kx[0, k] + 2 * kx[1, k] + 2 * kx[2, k] + kx[3, k])
    for k in range(ns):
        s_new[k] = s[k] + w * (ks[0, k] + 2 * ks[1, k] + 2 * ks[2, k] + ks[3, k])
    project(s_new, ap)


@_kernel
def sample(x, s, u_des, y0, kx, out1, cp, samp_c, samp_b):
    """The recorded quantities at a sample (engine._record) from the state, the first stage's
    derivative ``kx[0]`` and outputs ``out1``: ``samp_c`` (13,4) CORNER_SIGNALS, ``samp_b`` (6,)."""
    for i in range(4):
        samp_c[C_BODY_ACCEL, i] = out1[O_YSDD, i]
        samp_c[C_DEFL, i] = out1[O_DEFL, i]
        samp_c[C_DEFL_RATE, i] = out1[O_DEFL_RATE, i]
        samp_c[C_TYRE_DEFL, i] = x[3 + i] - y0[i]
        samp_c[C_ROAD, i] = y0[i]
        samp_c[C_FORCE, i] = out1[O_FORCE, i]
        samp_c[C_FORCE_DES, i] = u_des[i]
        samp_c[C_TYRE_LOAD, i] = cp.static_tyre_load[i] + out1[O_TYRE, i]
        samp_c[C_BUMP, i] = out1[O_BUMP, i]
        samp_c[C_WHEEL_ACCEL, i] = out1[O_ZUDD, i]
        samp_c[C_SPOOL, i] = out1[O_SPOOL, i]
        samp_c[C_FORCE_FILT, i] = out1[O_CMD, i]
        samp_c[C_THETA, i] = out1[O_THETA, i]
    for k in range(3):
        samp_b[k] = kx[0, 7 + k]
        samp_b[3 + k] = x[k]


@_leaf
def _finite4(v):
    for i in range(4):
        if not math.isfinite(v[i]):
            return False
    return True


@_kernel
def state_code(x, s, y, cp, ap):
    """FAIL_OK, FAIL_NONFINITE or FAIL_BOUND for state ``x``, ``s`` with the road ``y`` under it."""
    for k in range(N_PLANT):
        if not math.isfinite(x[k]):
            return FAIL_NONFINITE
    for k in range(N_INNER):
        if not math.isfinite(s[k]):
            return FAIL_NONFINITE
    if abs(x[1]) > MAX_ANGLE_RAD or abs(x[2]) > MAX_ANGLE_RAD:
        return FAIL_BOUND
    hydraulic = ap.law != LAW_IDEAL
    fmax = MAX_FORCE_FACTOR * ap.force_cap
    for i in range(4):
        Ti = cp.T[i]
        ys = Ti[0] * x[0] + Ti[1] * x[1] + Ti[2] * x[2]
        if abs(ys - x[3 + i]) > MAX_STROKE_M or abs(x[3 + i] - y[i]) > MAX_STROKE_M:
            return FAIL_BOUND
        if hydraulic and abs(s[4 + i]) > fmax:
            return FAIL_BOUND
    return FAIL_OK


# ======================================================================================= metrics
@_leaf
def _sos_step(sos, wkb, ch, v):
    # scipy.signal.sosfilt's direct form II transposed, one sample; filter ch's states in wkb
    y = v
    base = ch * sos.shape[0] * 2
    for q in range(sos.shape[0]):
        z = base + 2 * q
        yq = sos[q, 0] * y + wkb[z]
        wkb[z] = sos[q, 1] * y - sos[q, 4] * yq + wkb[z + 1]
        wkb[z + 1] = sos[q, 2] * y - sos[q, 5] * yq
        y = yq
    return y


@_kernel
def accumulate(acc, wk, samp_c, samp_b, limit, static, sos):
    """Add one sample of a scenario to the streaming metrics: the one definition of them.

    ``acc`` (N_ACC,) and ``wk`` (5*S*2,): the scenario's rows of :func:`new_accumulators`; ``samp_c`` (13,4) /
    ``samp_b`` (6,) in CORNER_SIGNALS / BODY_SIGNALS order (the energy uses the deflection_rate
    row as v_rel); ``limit`` the rattle limit; ``static`` (4,) static tyre loads; ``sos`` the Wk
    filter (metrics.wk_sos).
    """
    first = acc[A_COUNT] == 0.0
    for c in range(N_CS):
        for i in range(4):
            v = samp_c[c, i]
            q = c * 4 + i
            acc[A_SQ_C + q] += v * v
            acc[A_PK_C + q] = max(acc[A_PK_C + q], abs(v))
    for c in range(N_BS):
        v = samp_b[c]
        acc[A_SQ_B + c] += v * v
        acc[A_PK_B + c] = max(acc[A_PK_B + c], abs(v))
    for i in range(4):
        load = samp_c[C_TYRE_LOAD, i]
        dyn = load - static[i]
        acc[A_DYN + i] += dyn * dyn
        acc[A_PK_DYN + i] = max(acc[A_PK_DYN + i], abs(dyn))
        if load <= 0.0:
            acc[A_OFF + i] += 1.0
        on = abs(samp_c[C_DEFL, i]) > limit
        if on and (first or acc[A_PREV_ON + i] == 0.0):  # a contact is a rising edge (or on at t = 0)
            acc[A_CONTACTS + i] += 1.0
        acc[A_PREV_ON + i] = 1.0 if on else 0.0
        acc[A_ENERGY + i] += abs(samp_c[C_FORCE, i] * samp_c[C_DEFL_RATE, i])
        aw = _sos_step(sos, wk, i, samp_c[C_BODY_ACCEL, i])
        acc[A_WK_SQ + i] += aw * aw
        acc[A_WK_4 + i] += aw ** 4
    aw = _sos_step(sos, wk, np.int64(4), samp_b[0])
    acc[A_WK_SQ + 4] += aw * aw
    acc[A_WK_4 + 4] += aw ** 4
    acc[A_COUNT] += 1.0


@_kernel
def _keep_bad(bad, b, x_new, s_new, y, from_input):
    for q in range(N_PLANT):
        bad[b, q] = x_new[q]
    for q in range(N_INNER):
        bad[b, N_PLANT + q] = s_new[q]
    for i in range(4):
        bad[b, N_PLANT + N_INNER + i] = y[i]
    bad[b, N_BAD - 1] = from_input


@_kernel
def _record_sample(rec_c, rec_b, row, b, channels, samp_c, samp_b):
    for q in range(channels.shape[0]):
        for i in range(4):
            rec_c[row, b, q, i] = samp_c[channels[q], i]
    for k in range(N_BS):
        rec_b[row, b, k] = samp_b[k]


@_kernel
def _one_step(xb, sb, u_des, y0, y0h, y01, k, total, dt, cp, ap, b, kx, ks, xt, st, out1, out, x_new, s_new,
              samp_c, samp_b, record, rec_c, rec_b, rec_start, channels, do_metrics, acc, wk, sos, fail_step,
              fail_code, bad, cmd):
    """Sample k of scenario b and the step to k + 1, shared by both drivers. False: it failed.

    ``acc``, ``wk`` are scenario b's rows of the accumulators (only used with ``do_metrics``)."""
    bad_input = not (_finite4(y0) and _finite4(u_des))
    advance = k < total - 1  # the last sample is recorded, not integrated past
    # a bad input is integrated too (cold path): the state it would have led to, for the caller's
    # failure message (one call site: one compiled rk4_step)
    rk4_step(xb, sb, u_des, y0, y0h, y01, dt, cp, ap, kx, ks, xt, st, out1, out, x_new, s_new, advance or bad_input,
             cmd)
    if bad_input:
        fail_step[b] = k
        fail_code[b] = FAIL_NONFINITE
        _keep_bad(bad, b, x_new, s_new, y01, 1.0)
        return False
    if record or do_metrics:
        sample(xb, sb, u_des, y0, kx, out1, cp, samp_c, samp_b)
        if record:
            _record_sample(rec_c, rec_b, k - rec_start, b, channels, samp_c, samp_b)
        if do_metrics:
            accumulate(acc, wk, samp_c, samp_b, cp.rattle_limit, cp.static_tyre_load, sos)
    if advance:
        code = state_code(x_new, s_new, y01, cp, ap)
        if code != FAIL_OK:  # frozen at the last good state
            fail_step[b] = k + 1
            fail_code[b] = code
            _keep_bad(bad, b, x_new, s_new, y01, 0.0)
            return False
        for q in range(N_PLANT):
            xb[q] = x_new[q]
        for q in range(N_INNER):
            sb[q] = s_new[q]
    return True


@_jit
def step_batch(x, s, u_des, y, k, nsteps, total, dt, car, act, record, rec_c, rec_b, rec_start, channels,
               do_metrics, acc, wk, sos, fail_step, fail_code, bad, u_rate, with_rate):
    """Samples ``k .. k + nsteps - 1`` and their RK4 steps of every live scenario, for desired forces
    from Python: one step per call for a Python controller (it sees each step's state), a block of
    steps for a command signal of time alone (its forces known in advance, e.g. ``analysis.SineForce``).

    Parameters
    ----------
    x : (N,14), s : (N,20) states at sample ``k``, advanced in place to ``k + nsteps`` (a scenario
        that fails keeps its last good state).
    u_des : (nsteps,N,4) desired forces of the outer controller, each held over its step.
    y : (nsteps,3,N,4) road at t, t + dt/2, t + dt of each step.
    k, nsteps, total : first sample index, samples in this call and number of samples of the run
        (the last, ``total - 1``, is not integrated past).
    dt : step (s). car, act : CarRecord, ActuatorRecord.
    record : write the sample to ``rec_c[k - rec_start, :, q] = sample[channels[q]]`` (R,N,K,4)
        and ``rec_b[k - rec_start]`` (R,N,6).
    do_metrics : add the sample to ``acc``, ``wk`` (:func:`new_accumulators`; Wk filter ``sos``).
    fail_step, fail_code : (N,) int, -1 / 0 while the scenario is healthy; a failed scenario is
        skipped (no integration, recording or metrics).
    bad : (N, N_BAD) what a failing scenario reached (:data:`BAD_FIELDS`), written once, at its
        failure: the state after the failing step, the road under it, and 1.0 when the cause was
        a non-finite input (road or desired force at sample ``fail_step``) rather than the state.
    u_rate, with_rate : (nsteps,3,2,N,4) a command signal's force and rate at t, t + dt/2, t + dt of
        each step (any (1,3,2,N,4) array when not ``with_rate``), and whether the controller gave
        them: a scenario whose inner loop asks for the continuous command path (``act.continuous``)
        then follows the signal at each stage's time (``CMD_SIGNAL``), ARC on its exact rate;
        otherwise ``u_des`` is held and filtered (``CMD_FILTERED``).
    """
    # Serial on purpose: a parallel region per step costs more than the step (tens of microseconds
    # to wake the threads, milliseconds on a busy machine); the Python controller dominates anyway.
    buf = np.zeros((N_CB, N_PLANT + 4))
    filtered = Command(CMD_FILTERED, N_PLANT, 0.0, dt, buf)
    hold = Command(CMD_SIGNAL, N_PLANT, 0.0, dt, buf)
    kx, ks, xt, st = np.empty((4, N_PLANT)), np.empty((4, N_INNER)), np.empty(N_PLANT), np.empty(N_INNER)
    out1, out, x_new, s_new = np.empty((N_OUT, 4)), np.empty((N_OUT, 4)), np.empty(N_PLANT), np.empty(N_INNER)
    samp_c, samp_b = np.empty((N_CS, 4)), np.empty(N_BS)
    for j in range(nsteps):
        jr = j if with_rate else 0
        _stepped(x, s, u_des[j], y[j], k + j, total, dt, car, act, record, rec_c, rec_b, rec_start, channels,
                 do_metrics, acc, wk, sos, fail_step, fail_code, bad, kx, ks, xt, st, out1, out, x_new, s_new, samp_c,
                 samp_b, filtered, hold, u_rate[jr], with_rate)


@_kernel
def _stepped(x, s, u_des, y, k, total, dt, car, act, record, rec_c, rec_b, rec_start, channels, do_metrics, acc, wk,
             sos, fail_step, fail_code, bad, kx, ks, xt, st, out1, out, x_new, s_new, samp_c, samp_b, filtered, hold,
             u_rate, with_rate):
    # step_batch's loop over scenarios, without reference counting (see _kernel)
    for b in range(x.shape[0]):
        if fail_step[b] >= 0:
            continue
        row = b if do_metrics else 0  # without metrics the accumulators are a dummy row
        cmd = filtered
        if with_rate and act.continuous[b]:
            cmd = hold
            for j in range(3):
                for c in range(4):
                    hold.buf[CB_HELD + 2 * j, c] = u_rate[j, 0, b, c]
                    hold.buf[CB_HELD + 2 * j + 1, c] = u_rate[j, 1, b, c]
        _one_step(x[b], s[b], u_des[b], y[0, b], y[1, b], y[2, b], k, total, dt, car_scenario(car, b),
                  actuator_scenario(act, b), b, kx, ks, xt, st, out1, out, x_new, s_new, samp_c, samp_b, record,
                  rec_c, rec_b, rec_start, channels, do_metrics, acc[row], wk[row], sos, fail_step, fail_code, bad, cmd)


@_kernel
def _fused_block(xb, sb, k0, nsteps, total, dt, disp, vel, b, cp, ap, cs, gains, rules, u, y0, y0h, y01, kx, ks, xt,
                 st, out1, out, x_new, s_new, samp_c, samp_b, record, rec_c, rec_b, rec_start, channels, do_metrics,
                 acc, wk, sos, fail_step, fail_code, bad, cmd):
    # run_fused's per-scenario loop, without reference counting (see _kernel)
    # without metrics the accumulators are a dummy row (no ternary on the index: the parfor index
    # is unsigned and would unify with a literal 0 to float)
    accb = acc[b] if do_metrics else acc[0]
    wkb = wk[b] if do_metrics else wk[0]
    for j in range(nsteps):
        k = k0 + j
        for i in range(4):  # copies, not views of disp
            y0[i] = disp[j, 0, b, i]
            y0h[i] = disp[j, 1, b, i]
            y01[i] = disp[j, 2, b, i]
        if cmd.mode == CMD_PDC:
            for i in range(4):  # the road's velocity at the four stages (x_d' of an 18-state design)
                cmd.buf[CB_YD + 0, i] = vel[j, 0, b, i]
                cmd.buf[CB_YD + 1, i] = vel[j, 1, b, i]
                cmd.buf[CB_YD + 2, i] = vel[j, 1, b, i]
                cmd.buf[CB_YD + 3, i] = vel[j, 2, b, i]
            pdc_blend(xb, y0, cp, cs, gains, rules, cmd, u)
        else:
            pdc_force(xb, y0, cp, cs, gains, rules, u)
        ok = _one_step(xb, sb, u, y0, y0h, y01, k, total, dt, cp, ap, b, kx, ks, xt, st, out1, out, x_new, s_new,
                       samp_c, samp_b, record, rec_c, rec_b, rec_start, channels, do_metrics, accb, wkb, sos,
                       fail_step, fail_code, bad, cmd)
        if not ok or k == total - 1:
            return


@_jit_inner
def _fused_scratch(b, x, s, dt, act, ctrl):
    # scenario b's copies of its state and gain set and _fused_block's scratch arrays, allocated
    # here (with reference counting) for a block that runs without
    g = ctrl.index[b]
    cs = controller_scenario(ctrl, g)
    cmd = Command(CMD_PDC if act.continuous[b] else CMD_FILTERED, N_PLANT + 4 if cs.road_in_state else N_PLANT,
                  cs.force_limit, dt, np.zeros((N_CB, N_PLANT + 4)))
    return (x[b].copy(), s[b].copy(), cs, ctrl.gains[g].copy(), ctrl.rules[g].copy(), cmd, np.empty(4), np.empty(4),
            np.empty(4), np.empty(4), np.empty((4, N_PLANT)), np.empty((4, N_INNER)), np.empty(N_PLANT),
            np.empty(N_INNER), np.empty((N_OUT, 4)), np.empty((N_OUT, 4)), np.empty(N_PLANT), np.empty(N_INNER),
            np.empty((N_CS, 4)), np.empty(N_BS))


@_kernel
def _fused_store(x, s, b, xb, sb):
    for q in range(N_PLANT):  # element by element: a slice assignment compiles numba's shape-error message
        x[b, q] = xb[q]
    for q in range(N_INNER):
        s[b, q] = sb[q]


# The two fused drivers run the same three calls per scenario (scratch, block, store), written out in
# each: a shared function around them would be one more level of compiled code that LLVM optimizes
# again with everything below it (a second or more of a first run).
@nb.njit(cache=True, error_model="numpy", parallel=True)
def run_fused(x, s, k0, nsteps, total, dt, disp, vel, car, act, ctrl, record, rec_c, rec_b, rec_start, channels,
              do_metrics, acc, wk, sos, fail_step, fail_code, bad):
    """Samples ``k0 .. k0 + nsteps - 1`` of every scenario with the PDC controller inside the loop.

    As :func:`step_batch` with the outer controller (``ctrl``, a ControllerRecord) inside:
    ``disp`` and ``vel`` (nsteps,3,N,4) are the road's displacement and velocity at t, t + dt/2,
    t + dt of each step. A scenario whose inner loop has ``act.continuous`` evaluates the outer law
    at every RK4 stage with its exact derivative (:func:`pdc_blend`, :func:`stage`); the others
    hold :func:`pdc_force` of the sample over the step. Parallel over scenarios, one parallel
    region per call; :func:`run_fused_serial` is the same loop on one thread (the same numbers,
    bit for bit: the scenarios are independent), for a batch too small to share out, and a
    fraction of the compile time.
    """
    for b0 in nb.prange(x.shape[0]):
        b = np.int64(b0)  # the parfor's index is unsigned; a second type would compile second copies
        if fail_step[b] >= 0:
            continue
        xb, sb, cs, gains, rules, cmd, u, y0, y0h, y01, kx, ks, xt, st, out1, out, x_new, s_new, samp_c, samp_b = \
            _fused_scratch(b, x, s, dt, act, ctrl)
        _fused_block(xb, sb, k0, nsteps, total, dt, disp, vel, b, car_scenario(car, b), actuator_scenario(act, b), cs,
                     gains, rules, u, y0, y0h, y01, kx, ks, xt, st, out1, out, x_new, s_new, samp_c, samp_b, record,
                     rec_c, rec_b, rec_start, channels, do_metrics, acc, wk, sos, fail_step, fail_code, bad, cmd)
        _fused_store(x, s, b, xb, sb)


@_jit
def run_fused_serial(x, s, k0, nsteps, total, dt, disp, vel, car, act, ctrl, record, rec_c, rec_b, rec_start,
                     channels, do_metrics, acc, wk, sos, fail_step, fail_code, bad):
    """:func:`run_fused` on one thread (same arguments, same numbers)."""
    for b in range(x.shape[0]):
        if fail_step[b] >= 0:
            continue
        xb, sb, cs, gains, rules, cmd, u, y0, y0h, y01, kx, ks, xt, st, out1, out, x_new, s_new, samp_c, samp_b = \
            _fused_scratch(b, x, s, dt, act, ctrl)
        _fused_block(xb, sb, k0, nsteps, total, dt, disp, vel, b, car_scenario(car, b), actuator_scenario(act, b), cs,
                     gains, rules, u, y0, y0h, y01, kx, ks, xt, st, out1, out, x_new, s_new, samp_c, samp_b, record,
                     rec_c, rec_b, rec_start, channels, do_metrics, acc, wk, sos, fail_step, fail_code, bad, cmd)
        _fused_store(x, s, b, xb, sb)


def fused_driver(n: int):
    """The driver a batch of ``n`` scenarios runs on: :func:`run_fused` (parallel) when there are
    at least two scenarios and two numba threads to share them, else :func:`run_fused_serial`
    (a one-scenario run never compiles the parallel driver)."""
    return run_fused if n >= 2 and nb.get_num_threads() >= 2 else run_fused_serial


@_jit
def accumulate_signals(corner, body, limit, static, sos, acc, wk):
    """Run :func:`accumulate` over recorded samples: ``corner`` (T,N,13,4), ``body`` (T,N,6);
    ``limit`` (N,), ``static`` (N,4). Serial: metrics are taken one scenario at a time
    (``metrics.metrics``), and a parallel loop would cost more to compile than it saves."""
    n = corner.shape[1]
    for b in range(n):
        # the static loads as the drivers pass them (a CarScenario's tuple): one compiled accumulate
        st = (static[b, 0], static[b, 1], static[b, 2], static[b, 3])
        for t in range(corner.shape[0]):
            accumulate(acc[b], wk[b], corner[t, b], body[t, b], limit[b], st, sos)


# ==================================================================================== batch wrappers
@_jit
def plant_rhs_batch(x, u, y0, car):
    """:func:`plant_rhs` of every scenario for actual forces ``u`` (N,4): dx (N,14), out (N,N_OUT,4)."""
    n = x.shape[0]
    dx = np.zeros((n, N_PLANT))
    out = np.zeros((n, N_OUT, 4))
    for b in range(n):
        for i in range(4):
            out[b, O_FORCE, i] = u[b, i]
        plant_rhs(x[b], y0[b], car_scenario(car, b), dx, b, out[b])
    return dx, out


@_jit
def actuator_force_batch(s, u_des, act):
    """:func:`actuator_force` of every scenario (N,4)."""
    n = s.shape[0]
    out = np.zeros((n, N_OUT, 4))
    for b in range(n):
        actuator_force(s[b], u_des[b], actuator_scenario(act, b), out[b])
    return out[:, O_FORCE].copy()


@_jit
def actuator_rhs_batch(s, u_des, rel_vel, rel_acc, act):
    """:func:`actuator_rhs` of every scenario: ds (N,20), spool (N,4), theta_hat (N,4)."""
    n = s.shape[0]
    ds = np.zeros((n, N_INNER))
    out = np.zeros((n, N_OUT, 4))
    for b in range(n):
        for i in range(4):
            out[b, O_DEFL_RATE, i] = rel_vel[b, i]
            out[b, O_RELACC, i] = rel_acc[b, i]
        actuator_rhs(s[b], u_des[b], actuator_scenario(act, b), ds, b, out[b], np.bool_(False), np.zeros((3, 4)))
    return ds, out[:, O_SPOOL].copy(), out[:, O_THETA].copy()


@_jit
def project_batch(s, act):
    """:func:`project` of every scenario, in place."""
    for b in range(s.shape[0]):
        project(s[b], actuator_scenario(act, b))


@_jit
def pdc_force_batch(x, y0, car, ctrl):
    """:func:`pdc_force` of every scenario (N,4)."""
    u = np.empty((x.shape[0], 4))
    for b in range(x.shape[0]):
        g = ctrl.index[b]
        pdc_force(x[b], y0[b], car_scenario(car, b), controller_scenario(ctrl, g), ctrl.gains[g], ctrl.rules[g],
                  u[b])
    return u


@_jit
def membership_batch(h, low, high, shape):
    """The membership M1 of :func:`pdc_force` for every deflection in ``h`` (any shape, m)."""
    flat = h.ravel()
    out = np.empty(flat.size)
    for q in range(flat.size):
        out[q] = _membership(flat[q], low, high, shape)
    return out.reshape(h.shape)


@_jit
def state_code_batch(x, s, y, car, act):
    """:func:`state_code` of every scenario (N,) for states ``x`` (N,14), ``s`` (N,20), road ``y`` (N,4)."""
    code = np.empty(x.shape[0], dtype=np.int64)
    for b in range(x.shape[0]):
        code[b] = state_code(x[b], s[b], y[b], car_scenario(car, b), actuator_scenario(act, b))
    return code


@_jit
def rule_weights_batch(h, low, high, shape, rules):
    """PDC blend weights (M,R) of :func:`pdc_force` for corner deflections ``h`` (M,4), rules (R,4)."""
    w = np.empty((h.shape[0], rules.shape[0]))
    for q in range(h.shape[0]):
        m = (_membership(h[q, 0], low, high, shape), _membership(h[q, 1], low, high, shape),
             _membership(h[q, 2], low, high, shape), _membership(h[q, 3], low, high, shape))
        for r in range(rules.shape[0]):
            w[q, r] = _rule_weight(rules, r, m)
    return w


@_jit
def pdc_rate_batch(x, xdot, y0, y0dot, car, ctrl):
    """The continuous command path's desired force and its time derivative, (N,4) each, at states
    ``x`` moving as ``xdot`` (N,14) over road ``y0`` moving as ``y0dot`` (N,4): :func:`pdc_blend`,
    :func:`desired_force` and :func:`desired_rate`, as :func:`stage` uses them."""
    n = x.shape[0]
    f = np.empty((n, 4))
    fd = np.empty((n, 4))
    kx = np.empty((1, N_PLANT))
    u = np.empty(4)
    for b in range(n):
        g = ctrl.index[b]
        cs = controller_scenario(ctrl, g)
        cmd = Command(CMD_PDC, N_PLANT + 4 if cs.road_in_state else N_PLANT, cs.force_limit, 0.0,
                      np.zeros((N_CB, N_PLANT + 4)))
        pdc_blend(x[b], y0[b], car_scenario(car, b), cs, ctrl.gains[g], ctrl.rules[g], cmd, u)
        for k in range(N_PLANT):
            kx[0, k] = xdot[b, k]
        desired_rate(kx, np.int64(0), cmd, y0dot[b])
        for c in range(4):
            f[b, c] = cmd.buf[CB_U, c]
            fd[b, c] = cmd.buf[CB_U + 1, c]
    return f, fd


@_jit
def actuator_rhs_command_batch(s, f_d, f_d_rate, rel_vel, rel_acc, act):
    """:func:`actuator_rhs` of every scenario on the continuous command path: the law tracks
    ``f_d`` (N,4) with the derivative ``f_d_rate``; returns ds (N,20) and the spool (N,4)."""
    n = s.shape[0]
    ds = np.zeros((n, N_INNER))
    out = np.zeros((n, N_OUT, 4))
    ucmd = np.zeros((3, 4))
    for b in range(n):
        for i in range(4):
            out[b, O_DEFL_RATE, i] = rel_vel[b, i]
            out[b, O_RELACC, i] = rel_acc[b, i]
            ucmd[0, i] = f_d[b, i]
            ucmd[1, i] = f_d_rate[b, i]
        actuator_rhs(s[b], f_d[b], actuator_scenario(act, b), ds, b, out[b], np.bool_(True), ucmd)
    return ds, out[:, O_SPOOL].copy()
