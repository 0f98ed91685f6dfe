"""Scalar metrics of a simulation: RMS and peak of every signal, ISO 2631-1 comfort, rattle
space, road holding, actuator effort.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from suspension.exceptions import ParameterError, ParameterTypeError
from suspension.model.params import CORNERS
from suspension.simulation.results import Results
from suspension.validation import check_array, check_index, check_number, check_type, short_repr

__all__ = ["wk_filter", "wk_sos", "wk_weighted", "metrics", "rms", "peak", "ride_metrics", "check_sample_rate",
           "MIN_SAMPLE_RATE_HZ", "metric_dicts", "metrics_from_signals", "metrics_of_results"]

MIN_SAMPLE_RATE_HZ = 250.0  # Wk reaches 100 Hz; the bilinear transform needs fs well above 2 x 100 Hz


def check_sample_rate(dt_s: float, name: str = "dt") -> None:
    """Refuse a step the ISO 2631-1 weighting cannot be computed at, before any run.

    Parameters
    ----------
    dt_s : sample time (s) of the run whose metrics will be computed.
    name : the option or field the value came from, for the message.

    Raises
    ------
    ParameterError
        ``dt_s`` is not a finite number > 0, or ``1/dt_s`` is below 250 Hz (``dt_s > 0.004``).
    """
    check_number(name, dt_s, lo=0.0, unit="s", whole=True)
    if 1.0 / dt_s < MIN_SAMPLE_RATE_HZ:
        raise ParameterError(f"{name} = {dt_s!r}: the ISO 2631-1 comfort weighting needs a sample rate >="
                             f" {MIN_SAMPLE_RATE_HZ:g} Hz, i.e. a step <= {1 / MIN_SAMPLE_RATE_HZ:g} s")


def rms(x: np.ndarray, axis: int = 0) -> np.ndarray:
    """Root mean square of ``x`` along ``axis`` (every sample, the first included).

    Parameters
    ----------
    x : ndarray
        Samples, in any unit.
    axis : int
        The time axis.

    Returns
    -------
    ndarray
        ``sqrt(mean(x**2))``, in the unit of ``x``; ``x`` without ``axis``.

    Examples
    --------
    >>> import numpy as np
    >>> float(rms(np.array([3.0, 4.0])))  # sqrt((9 + 16) / 2)
    3.5355339059327378
    """
    x = check_array("x", x, finite=False, min_size=1)
    return np.sqrt(np.mean(np.square(x), axis=_axis(axis, x)))


def peak(x: np.ndarray, axis: int = 0) -> np.ndarray:
    """Largest magnitude ``max |x|`` along ``axis``.

    Parameters
    ----------
    x : ndarray
        Samples, in any unit.
    axis : int
        The time axis.

    Returns
    -------
    ndarray
        In the unit of ``x``; ``x`` without ``axis``.

    Examples
    --------
    >>> import numpy as np
    >>> float(peak(np.array([-2.0, 1.0])))
    2.0
    """
    x = check_array("x", x, finite=False, min_size=1)
    return np.max(np.abs(x), axis=_axis(axis, x))


def _axis(axis: object, x: np.ndarray) -> int:
    """A time axis of ``x``: a whole number in -ndim .. ndim - 1."""
    if isinstance(axis, bool) or not isinstance(axis, (int, np.integer)) or not -x.ndim <= axis < x.ndim:
        raise ParameterError(f"axis = {axis!r}: must be an axis of x, a whole number from {-x.ndim} to {x.ndim - 1}")
    return int(axis)


def _wk_sections() -> list[tuple[tuple[float, float, float], tuple[float, float, float]]]:
    """Wk as four analog biquads ``(b0, b1, b2), (a0, a1, a2)`` of ``(b0 s^2 + b1 s + b2) / (a0 s^2 + a1 s + a2)``
    (s in rad/s): low-pass, transition, step, high-pass (the order of :func:`wk_sos`' sections), from
    the one definition of the weighting (:func:`suspension.model.comfort.wk_sections`)."""
    from suspension.model.comfort import wk_sections

    parts = wk_sections()
    pad = lambda c: tuple([0.0] * (3 - len(c)) + [float(x) for x in c])  # noqa: E731
    return [(pad(parts[k][0]), pad(parts[k][1])) for k in ("low_pass", "transition", "upward_step", "high_pass")]


def wk_filter():
    """ISO 2631-1 (1997) Annex A frequency weighting Wk (vertical, seated) as ``(num, den)`` in s.

    Product of band limiting (0.4 Hz high-pass, 100 Hz low-pass, Q = 1/sqrt2), the
    acceleration-velocity transition (f3 = f4 = 12.5 Hz, Q4 = 0.63) and the upward step
    (f5 = 2.37 Hz, Q5 = 0.91, f6 = 3.35 Hz, Q6 = 0.91).

    Returns
    -------
    num, den : ndarray
        Polynomial coefficients in ``s`` (rad/s), highest power first: degree 5 over degree 8.

    Examples
    --------
    The gain matches ISO 2631-1 Table 3 (Wk: 0.482 at 1 Hz, 0.967 at 4 Hz, 1.036 at 8 Hz):

    >>> import numpy as np
    >>> num, den = wk_filter()
    >>> [round(float(abs(np.polyval(num, 2j * np.pi * f) / np.polyval(den, 2j * np.pi * f))), 3) for f in (1, 4, 8)]
    [0.482, 0.967, 1.036]
    """
    num, den = np.array([1.0]), np.array([1.0])
    for b, a in _wk_sections():
        num, den = np.polymul(num, np.trim_zeros(b, "f")), np.polymul(den, a)
    return num, den


def wk_sos(dt_s: float) -> np.ndarray:
    """Second-order sections of Wk at sample time ``dt_s`` (bilinear transform), (S, 6).

    Each of Wk's four analog biquads (:func:`wk_filter`'s factors) maps in closed form: with
    ``s = K (1 - 1/z) / (1 + 1/z)``, ``K = 2 / dt_s``, ``b0 s^2 + b1 s + b2`` becomes
    ``(b0 K^2 + b1 K + b2) + 2 (b2 - b0 K^2) / z + (b0 K^2 - b1 K + b2) / z^2`` (likewise the
    denominator, by whose first coefficient the section is divided): the filter of
    ``scipy.signal.bilinear_zpk`` without designing it (tests/test_metrics.py checks the two agree).

    Parameters
    ----------
    dt_s : float
        Sample time (s); the rate ``1/dt_s`` must be at least :data:`MIN_SAMPLE_RATE_HZ`.

    Returns
    -------
    ndarray
        (4, 6) sections ``[b0, b1, b2, 1, a1, a2]`` in ``scipy.signal.sosfilt``'s layout (a fresh array).

    Raises
    ------
    ParameterError
        ``dt_s`` refused by :func:`check_sample_rate`.

    Examples
    --------
    >>> wk_sos(1e-3).shape
    (4, 6)
    """
    check_sample_rate(dt_s, "dt_s")
    k = 2.0 / float(dt_s)
    rows = []
    for b, a in _wk_sections():
        nb = (b[0] * k * k + b[1] * k + b[2], 2.0 * (b[2] - b[0] * k * k), b[0] * k * k - b[1] * k + b[2])
        da = (a[0] * k * k + a[1] * k + a[2], 2.0 * (a[2] - a[0] * k * k), a[0] * k * k - a[1] * k + a[2])
        rows.append([nb[0] / da[0], nb[1] / da[0], nb[2] / da[0], 1.0, da[1] / da[0], da[2] / da[0]])
    return np.array(rows)


def wk_weighted(accel: np.ndarray, dt_s: float) -> np.ndarray:
    """Wk-weighted acceleration along axis 0 (causal filter from rest at the first sample).

    Parameters
    ----------
    accel : ndarray
        Accelerations (m/s^2), time along axis 0.
    dt_s : float
        Sample time (s), as :func:`wk_sos` takes it.

    Returns
    -------
    ndarray
        The weighted acceleration (m/s^2), shaped like ``accel``.

    Raises
    ------
    ParameterError
        ``dt_s`` refused by :func:`check_sample_rate`.

    Examples
    --------
    >>> import numpy as np
    >>> wk_weighted(np.zeros((100, 4)), 1e-3).shape
    (100, 4)
    """
    from scipy import signal as sps

    accel = check_array("accel", accel, finite=False, min_size=1)
    return sps.sosfilt(wk_sos(dt_s), accel, axis=0)


def ride_metrics(accel: np.ndarray, dt_s: float) -> dict[str, np.ndarray]:
    """ISO 2631-1 weighted RMS (m/s^2) and VDV (m/s^1.75) of accelerations along axis 0.

    Parameters
    ----------
    accel : ndarray
        Accelerations (m/s^2), time along axis 0.
    dt_s : float
        Sample time (s), as :func:`wk_sos` takes it.

    Returns
    -------
    dict of str to ndarray
        ``wk_rms`` (m/s^2) and ``vdv`` (m/s^1.75, ``(sum aw^4 dt)^(1/4)``), ``accel`` without axis 0.

    Raises
    ------
    ParameterError
        ``dt_s`` refused by :func:`check_sample_rate`.

    Examples
    --------
    A 1 m/s^2 sine at 4 Hz for 20 s: Wk there is 0.967 (ISO 2631-1 Table 3), so the weighted
    RMS is about 0.967 / sqrt(2) = 0.684 and the VDV about 0.967 (3/8 x 20)^(1/4) = 1.600:

    >>> import numpy as np
    >>> t = np.arange(0.0, 20.0, 1e-3)
    >>> m = ride_metrics(np.sin(2 * np.pi * 4.0 * t)[:, None], 1e-3)
    >>> round(float(m["wk_rms"][0]), 2), round(float(m["vdv"][0]), 2)
    (0.68, 1.6)
    """
    aw = wk_weighted(accel, dt_s)
    return {"wk_rms": rms(aw), "vdv": (np.sum(aw ** 4, axis=0) * dt_s) ** 0.25}


def metrics(res: Results, i: int | None = None) -> dict[str, Any]:
    """All metrics of scenario ``i`` as a flat dict of floats (SI units, corner-suffixed names).

    ``rms_<signal>``/``peak_<signal>`` for every signal (the actuator force: ``rms_force_<C>``,
    ``peak_force_<C>``); ``wk_rms_body_accel_<C>``, ``vdv_body_accel_<C>``, ``wk_rms_heave_accel``;
    ``peak_deflection_ratio_<C>`` (peak over the rattle limit), ``bumpstop_contacts_<C>``;
    ``dynamic_tyre_load_ratio_<C>`` (RMS of the dynamic tyre load over the static load),
    ``peak_dynamic_tyre_load_ratio_<C>`` (its peak ``max |load - static|`` over the static load),
    ``time_tyre_off_s_<C>``; ``actuator_energy_j_<C>`` (sum of |F v_rel| dt, the mechanical work
    the actuator does or absorbs). RMS is over every sample, the first (t = 0) included.

    The numbers come from the compiled accumulators
    (:func:`suspension.core.metrics_from_signals`) that a streamed run feeds sample by
    sample, so a recorded and a streamed run share one definition of every metric. A signal the
    kernels do not record (a custom inner loop's) gets its RMS and peak here.

    Parameters
    ----------
    res : a recorded run.
    i : the scenario, ``0 <= i < res.n_scenarios``; may be left out when ``res`` holds one, and must
        be given for a batch (a batch's metrics are one dict per scenario: ``metrics(res, i)``).

    Returns
    -------
    dict of str to float or int

    Raises
    ------
    ParameterError
        ``res`` not a Results (``ParameterTypeError``), ``i`` out of range or not a whole number, or
        ``i`` left out for a batch of several scenarios.
    DivergedError
        For a scenario that diverged: its samples are no result, so it has no metrics.

    Examples
    --------
    >>> from suspension import VehicleParams, preset
    >>> from suspension.simulation.engine import simulate
    >>> m = metrics(simulate(VehicleParams(), preset("mild"), duration_s=0.1))
    >>> m["rms_force_FR"]
    0.0
    """
    from suspension import core as K

    check_type("res", res, Results)
    if i is None:
        if res.n_scenarios != 1:
            raise ParameterError(f"i = None: res holds {res.n_scenarios} scenarios; give i, 0 to {res.n_scenarios - 1}"
                                 " (metrics are per scenario)")
        i = 0
    i = check_index("i", i, res.n_scenarios)
    if res.time_s.size < 2:
        raise ParameterError(f"res: {res.time_s.size} sample(s); metrics need at least 2")
    res.check(i)
    dt = float(res.time_s[1] - res.time_s[0])
    limit = np.asarray(res.meta["rattle_limit_m"], dtype=float).reshape(-1)[i:i + 1]
    static = np.asarray(res.meta["static_tyre_load_n"], dtype=float).reshape(-1, 4)[i:i + 1]
    known = set(K.CORNER_SIGNALS) | set(K.BODY_SIGNALS)
    m = metrics_from_signals({k: v[:, i:i + 1] for k, v in res.signals.items() if k in known}, dt, limit,
                               static)[0]
    out: dict[str, Any] = {}
    for name, v in res.signals.items():  # per signal in the recording's order, then the rest
        x = v[:, i]
        suffixes = [f"_{c}" for c in CORNERS] if x.ndim == 2 else [""]
        if name not in known:
            r, p = rms(x), peak(x)
            m.update({f"rms_{name}{s}": float(np.atleast_1d(r)[k]) for k, s in enumerate(suffixes)})
            m.update({f"peak_{name}{s}": float(np.atleast_1d(p)[k]) for k, s in enumerate(suffixes)})
        for s in suffixes:
            out[f"rms_{name}{s}"] = m[f"rms_{name}{s}"]
            out[f"peak_{name}{s}"] = m[f"peak_{name}{s}"]
    out.update({k: v for k, v in m.items() if k not in out})
    return out


# ================================================================== metrics of the core's accumulators
def metric_dicts(acc_flat: np.ndarray, dt: float, rattle_limit: np.ndarray, static_tyre_load: np.ndarray,
                 present: Sequence[Sequence[str]]) -> list[dict[str, Any]]:
    """The accumulators ``acc_flat`` (N, N_ACC) as ``metrics.metrics`` names them, one dict per scenario.

    ``present[b]`` lists the recorded signals of scenario ``b`` (e.g. :func:`signal_names` of its
    law): each gets ``rms_<name>[_<C>]`` and ``peak_<name>[_<C>]``, then come the derived
    metrics. RMS is over every sample accumulated (t = 0 included). One name per metric: the
    actuator force is ``rms_force_<C>`` / ``peak_force_<C>`` (the old duplicates ``force_rms_<C>``,
    ``force_peak_<C>`` are gone).

    Parameters
    ----------
    acc_flat : ndarray
        (N, N_ACC) the compiled core's accumulators (:func:`suspension.core.new_accumulators`),
        after a run has fed them.
    dt : float
        Sample time (s) of the run.
    rattle_limit : ndarray
        (N,) each scenario's rattle limit (m), for ``peak_deflection_ratio_<C>``.
    static_tyre_load : ndarray
        (N, 4) static tyre loads (N), for ``dynamic_tyre_load_ratio_<C>``.
    present : sequence of sequence of str
        Per scenario, the signals that get ``rms_``/``peak_`` entries.

    Returns
    -------
    list of dict
        One per scenario, names as :func:`metrics`; a scenario with nothing accumulated has NaN.

    Raises
    ------
    ParameterError
        A bad ``dt``, ``acc_flat`` not a 2-D array, or ``present`` not one entry per scenario.
    """
    check_number("dt", dt, lo=0.0, unit="s", whole=True)
    acc_flat = check_array("acc_flat", acc_flat, ndim=2, finite=False)
    if len(present) != acc_flat.shape[0]:
        raise ParameterError(f"present: {len(present)} given for {acc_flat.shape[0]} scenario(s); give one per"
                             " scenario")
    # a scenario that failed at its first sample has nothing accumulated: NaN, not a warning
    with np.errstate(invalid="ignore", divide="ignore"):
        return _metric_dicts(acc_flat, dt, rattle_limit, static_tyre_load, present)


def _metric_dicts(acc_flat: np.ndarray, dt: float, rattle_limit: np.ndarray, static_tyre_load: np.ndarray,
                  present: Sequence[Sequence[str]]) -> list[dict[str, Any]]:
    from suspension import core as K  # the compiled core where it is used, not at import (a refusal needs none)

    acc = K.accumulator_view(acc_flat, np.empty((acc_flat.shape[0], 0)))
    # whole-batch arithmetic first, then plain Python floats per scenario (the dicts are the cost)
    cnt = acc.count[:, None]
    rms_c = np.sqrt(acc.sq_corner / cnt[:, :, None]).tolist()
    pk_c = acc.peak_corner.tolist()
    rms_b = np.sqrt(acc.sq_body / cnt).tolist()
    pk_b = acc.peak_body.tolist()
    wk_rms = np.sqrt(acc.wk_sq / cnt).tolist()
    vdv = ((acc.wk_4 * dt) ** 0.25).tolist()
    limit = np.asarray(rattle_limit, dtype=float).reshape(-1)
    ratio = (acc.peak_corner[:, K.C_DEFL] / limit[:, None]).tolist()
    contacts = acc.contacts.astype(np.int64)
    static = np.asarray(static_tyre_load, dtype=float)
    dyn = (np.sqrt(acc.dyn_tyre_sq / cnt) / static).tolist()
    dyn_pk = (acc.peak_dyn_tyre / static).tolist()
    off = (acc.off_ground * dt).tolist()
    energy = acc.energy * dt
    energy_total = energy.sum(axis=1).tolist()
    energy = energy.tolist()
    contacts_total = contacts.sum(axis=1).tolist()
    contacts = contacts.tolist()
    order = [(name, name in K.CORNER_SIGNALS,
              K.CORNER_SIGNALS.index(name) if name in K.CORNER_SIGNALS else K.BODY_SIGNALS.index(name))
             for name in K.RECORD_ORDER]
    out = []
    for b in range(acc.count.shape[0]):
        have = set(present[b])
        m: dict[str, Any] = {}
        for name, corner, q in order:
            if name not in have:
                continue
            if corner:
                for i, c in enumerate(CORNERS):
                    m[f"rms_{name}_{c}"] = rms_c[b][q][i]
                    m[f"peak_{name}_{c}"] = pk_c[b][q][i]
            else:
                m[f"rms_{name}"] = rms_b[b][q]
                m[f"peak_{name}"] = pk_b[b][q]
        for i, c in enumerate(CORNERS):
            m[f"wk_rms_body_accel_{c}"] = wk_rms[b][i]
            m[f"vdv_body_accel_{c}"] = vdv[b][i]
            m[f"peak_deflection_ratio_{c}"] = ratio[b][i]
            m[f"bumpstop_contacts_{c}"] = contacts[b][i]
            m[f"dynamic_tyre_load_ratio_{c}"] = dyn[b][i]
            m[f"peak_dynamic_tyre_load_ratio_{c}"] = dyn_pk[b][i]
            m[f"time_tyre_off_s_{c}"] = off[b][i]
            m[f"actuator_energy_j_{c}"] = energy[b][i]
        m["wk_rms_heave_accel"] = wk_rms[b][4]
        m["vdv_heave_accel"] = vdv[b][4]
        m["rattle_limit_m"] = float(limit[b])
        m["bumpstop_contacts_total"] = contacts_total[b]
        m["actuator_energy_j_total"] = energy_total[b]
        out.append(m)
    return out


def metrics_from_signals(signals: Mapping[str, np.ndarray], dt: float, rattle_limit: np.ndarray,
                         static_tyre_load: np.ndarray, sos: np.ndarray | None = None) -> list[dict[str, Any]]:
    """Metrics of recorded signals (engine naming, (T,N,4) or (T,N)), by the streaming accumulator.

    ``body_accel``, ``deflection``, ``force``, ``tyre_load`` and ``heave_accel`` are required;
    without ``deflection_rate`` the energy uses the deflection's numerical gradient (as
    metrics.metrics does). A signal this module does not know is refused (ValueError), so no
    metric is silently dropped.

    Parameters
    ----------
    signals : mapping of str to ndarray
        Recorded signals by engine name (SI units), corner signals (T, N, 4), body ones (T, N).
    dt : float
        Sample time (s).
    rattle_limit : ndarray
        (N,) rattle limit (m) per scenario.
    static_tyre_load : ndarray
        (N, 4) static tyre loads (N) per scenario.
    sos : ndarray, optional
        The Wk sections at ``dt`` (:func:`wk_sos`), when the caller has them already.

    Returns
    -------
    list of dict
        One per scenario, as :func:`metric_dicts`.

    Raises
    ------
    ParameterError
        A signal name this module does not know (a ``ValueError``), a required signal missing, a bad ``dt``.

    Examples
    --------
    A deflection held at 10 mm against an 80 mm rattle limit uses 1/8 of it:

    >>> import numpy as np
    >>> T, z = 200, np.zeros((200, 1, 4))
    >>> sig = {"body_accel": z, "deflection": z + 0.01, "force": z, "tyre_load": z + 3000.0,
    ...        "heave_accel": np.zeros((T, 1))}
    >>> m = metrics_from_signals(sig, 1e-3, np.array([0.08]), np.full((1, 4), 3000.0))[0]
    >>> m["peak_deflection_ratio_FR"], m["dynamic_tyre_load_ratio_FR"], m["bumpstop_contacts_total"]
    (0.125, 0.0, 0)
    """
    from suspension import core as K

    if not isinstance(signals, Mapping):
        raise ParameterTypeError(f"signals = {short_repr(signals)}: must be a mapping of signal name to array")
    check_number("dt", dt, lo=0.0, unit="s", whole=True)
    unknown = sorted(set(signals) - set(K.CORNER_SIGNALS) - set(K.BODY_SIGNALS))
    if unknown:
        raise ParameterError(f"signals: unknown signal(s) {', '.join(map(str, unknown))}; known:"
                             f" {', '.join(K.CORNER_SIGNALS + K.BODY_SIGNALS)}")
    missing = [k for k in ("body_accel", "deflection", "force", "tyre_load", "heave_accel") if k not in signals]
    if missing:
        raise ParameterError(f"signals: missing {', '.join(missing)} (each needed for the metrics)")
    if sos is None:
        sos = wk_sos(dt)
    defl = check_array("signals['deflection']", signals["deflection"], ndim=3, finite=False)
    t_len, n = defl.shape[:2]
    corner = np.zeros((t_len, n, K.N_CS, 4))
    body = np.zeros((t_len, n, K.N_BS))
    for name, v in signals.items():
        if name in K.CORNER_SIGNALS:
            corner[:, :, K.CORNER_SIGNALS.index(name)] = v
        else:
            body[:, :, K.BODY_SIGNALS.index(name)] = v
    if "deflection_rate" not in signals:  # the energy's v_rel, as metrics.metrics computes it
        corner[:, :, K.C_DEFL_RATE] = np.gradient(defl, dt, axis=0)
    acc, wk = K.new_accumulators(n, sos)
    limit = np.ascontiguousarray(rattle_limit, dtype=float).reshape(n)
    static = np.ascontiguousarray(static_tyre_load, dtype=float).reshape(n, 4)
    K.accumulate_signals(corner, body, limit, static, np.ascontiguousarray(sos, dtype=float), acc, wk)
    return metric_dicts(acc, dt, limit, static, [list(signals)] * n)


def metrics_of_results(res: Any) -> list[dict[str, Any]]:
    """:func:`metrics_from_signals` of a :class:`~suspension.simulation.results.Results` (its meta's limits).

    Parameters
    ----------
    res : Results
        A recorded run; its ``meta`` holds ``rattle_limit_m`` and ``static_tyre_load_n``.

    Returns
    -------
    list of dict
        One per scenario, as :func:`metric_dicts`.

    Examples
    --------
    >>> from suspension import VehicleParams, preset
    >>> from suspension.simulation.engine import simulate
    >>> res = simulate(VehicleParams(), preset("mild"), duration_s=0.1)
    >>> m = metrics_of_results(res)
    >>> len(m), m[0]["peak_deflection_ratio_FR"] == metrics(res)["peak_deflection_ratio_FR"]
    (1, True)
    """
    check_type("res", res, Results)
    dt = float(res.time_s[1] - res.time_s[0])
    return metrics_from_signals(res.signals, dt, np.asarray(res.meta["rattle_limit_m"], dtype=float),
                                np.asarray(res.meta["static_tyre_load_n"], dtype=float))
