"""Frequency response of the linear closed loop to road displacement under one corner.

For each state-feedback loop (:mod:`suspension.analysis.closedloop`: the passive car, an LQR gain,
or each rule of an H-infinity design) the response of twelve outputs to a road displacement at the
``input_corner`` alone (the other three held at zero), ideal actuator, no saturation:
``body_accel_<C>`` ((m/s^2)/m, the sprung mass over corner C), ``deflection_<C>`` (m/m,
suspension deflection) and ``tyre_deflection_<C>`` (m/m) for C in FR, FL, RR, RL. Magnitudes are
linear in those units; phases are in degrees, unwrapped along frequency from their principal value
at the lowest frequency.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from suspension.analysis.closedloop import closed_loop_poles, rule_closed_loop
from suspension.exceptions import ParameterError, SimulationError
from suspension.model.params import CORNERS, VehicleParams
from suspension.validation import check_array, check_index, check_number, check_type

__all__ = ["SIGNALS", "UNITS", "OUTPUTS", "MAX_POINTS", "FrequencyResponse", "check_frequency_options",
           "frequency_grid", "frequency_response", "long_table"]

#: The responses, each at the four corners, and their units per metre of road displacement.
SIGNALS = ("body_accel", "deflection", "tyre_deflection")
UNITS = {"body_accel": "(m/s^2)/m", "deflection": "m/m", "tyre_deflection": "m/m"}
#: The twelve output names, in column order.
OUTPUTS = tuple(f"{s}_{c}" for s in SIGNALS for c in CORNERS)
#: Most frequencies one response evaluates.
MAX_POINTS = 100_000


def check_frequency_options(fmin_hz: Any, fmax_hz: Any, points: Any, input_corner: Any) -> tuple[float, float, int]:
    """Check the frequency range, the number of points and the input corner before any work.

    Parameters
    ----------
    fmin_hz, fmax_hz : float
        The range (Hz): ``0 < fmin_hz < fmax_hz <= 1e4``.
    points : int
        Log-spaced frequencies, a whole number in 2 .. :data:`MAX_POINTS`.
    input_corner : str
        The corner whose road moves: FR, FL, RR or RL.

    Returns
    -------
    tuple
        ``(fmin_hz, fmax_hz, points)`` as float, float, int.

    Raises
    ------
    ParameterError
        The option that is wrong, its value and what is allowed (named as the CLI spells it).

    Examples
    --------
    >>> check_frequency_options(0.1, 30, 400, "FR")
    (0.1, 30.0, 400)
    >>> check_frequency_options(5.0, 1.0, 400, "FR")
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: --fmax-hz = 1.0: must be > --fmin-hz = 5.0 Hz
    """
    fmin = check_number("--fmin-hz", fmin_hz, lo=0.0, hi=1e4, unit="Hz", whole=True)
    fmax = check_number("--fmax-hz", fmax_hz, lo=0.0, hi=1e4, unit="Hz", whole=True)
    if not fmax > fmin:
        raise ParameterError(f"--fmax-hz = {fmax_hz!r}: must be > --fmin-hz = {fmin_hz!r} Hz")
    n = check_number("--points", points, lo=2.0, hi=float(MAX_POINTS), strict=False, integer=True, whole=True)
    if not isinstance(input_corner, str) or input_corner not in CORNERS:
        raise ParameterError(f"--input = {input_corner!r}: must be one of {', '.join(CORNERS)}")
    return fmin, fmax, int(n)


def frequency_grid(fmin_hz: float = 0.1, fmax_hz: float = 30.0, points: int = 400) -> np.ndarray:
    """Log-spaced frequencies from ``fmin_hz`` to ``fmax_hz`` (both included).

    Parameters
    ----------
    fmin_hz, fmax_hz : float
        The range (Hz), ``0 < fmin_hz < fmax_hz``.
    points : int
        How many (2 .. :data:`MAX_POINTS`).

    Returns
    -------
    ndarray
        (points,) frequencies in Hz.

    Raises
    ------
    ParameterError
        See :func:`check_frequency_options`.

    Examples
    --------
    >>> frequency_grid(1.0, 100.0, 3).tolist()
    [1.0, 10.0, 100.0]
    """
    fmin, fmax, n = check_frequency_options(fmin_hz, fmax_hz, points, "FR")
    return np.geomspace(fmin, fmax, n)


@dataclass(frozen=True, eq=False)
class FrequencyResponse:
    """The responses of one or several closed loops on one frequency grid.

    Attributes
    ----------
    frequency_hz : ndarray
        (F,) frequencies (Hz).
    input_corner : str
        The corner whose road moves.
    loops : tuple of str
        One name per closed loop (``passive``, ``lqr``, ``rule 1`` ...).
    magnitude : ndarray
        (L, F, 12) linear magnitudes of :data:`OUTPUTS` per metre of road (units :data:`UNITS`).
    phase_deg : ndarray
        (L, F, 12) phases (deg), unwrapped along frequency.
    rules : ndarray or None
        (L, 4) each loop's premise (lambda per corner, 1 the acceleration-weighted, comfort,
        branch, 0 the deflection-weighted one) for a fuzzy design's rules, else None.
    poles : tuple of ndarray
        Each loop's closed-loop poles (1/s), all stable.
    """

    frequency_hz: np.ndarray
    input_corner: str
    loops: tuple[str, ...]
    magnitude: np.ndarray
    phase_deg: np.ndarray
    rules: np.ndarray | None
    poles: tuple[np.ndarray, ...]

    def table(self) -> dict[str, np.ndarray]:
        """Columns for ``frequency.csv``: (``rule``), ``frequency_hz``, then each output's magnitude
        under its name and its phase as ``<name>_phase_deg``; several loops are stacked, one block
        of rows per loop, with the ``rule`` column (1..R) first.

        Returns
        -------
        dict of str to ndarray
            Equal-length columns (:func:`suspension.outputs.write_table`).

        Examples
        --------
        >>> fr = frequency_response(None, fmin_hz=1.0, fmax_hz=10.0, points=2)
        >>> list(fr.table())[:3]
        ['frequency_hz', 'body_accel_FR', 'body_accel_FR_phase_deg']
        """
        n_loops, n_f = self.magnitude.shape[:2]
        cols: dict[str, np.ndarray] = {}
        if n_loops > 1:
            cols["rule"] = np.repeat(np.arange(1, n_loops + 1), n_f)
        cols["frequency_hz"] = np.tile(self.frequency_hz, n_loops)
        for k, name in enumerate(OUTPUTS):
            cols[name] = self.magnitude[:, :, k].ravel()
            cols[f"{name}_phase_deg"] = self.phase_deg[:, :, k].ravel()
        return cols

    def peaks(self, loop: int = 0) -> dict[str, dict[str, float]]:
        """Each output's largest magnitude over the grid and where it is.

        Parameters
        ----------
        loop : int
            The loop's index in :attr:`loops`.

        Returns
        -------
        dict
            Output name -> ``{"peak": magnitude, "at_hz": frequency}``.

        Examples
        --------
        >>> fr = frequency_response(None, fmin_hz=0.5, fmax_hz=20.0, points=200)
        >>> 9.0 < fr.peaks()["tyre_deflection_FR"]["at_hz"] < 10.0  # the wheel hop
        True
        """
        loop = check_index("loop", loop, len(self.loops), "loop")
        out = {}
        for k, name in enumerate(OUTPUTS):
            i = int(np.argmax(self.magnitude[loop, :, k]))
            out[name] = {"peak": float(self.magnitude[loop, i, k]), "at_hz": float(self.frequency_hz[i])}
        return out


def frequency_response(vehicle: VehicleParams | None = None, gains: np.ndarray | None = None, *,
                       input_corner: str = "FR", fmin_hz: float = 0.1, fmax_hz: float = 30.0, points: int = 400,
                       names: Sequence[str] | None = None, rules: np.ndarray | None = None) -> FrequencyResponse:
    """The frequency response of each rule's closed loop to road displacement at one corner.

    Parameters
    ----------
    vehicle : VehicleParams, optional
        The car (default the paper's Table 2).
    gains : ndarray, optional
        ``(R, 4, 14)`` or ``(R, 4, 18)`` state-feedback gains, one closed loop each
        (:func:`~suspension.analysis.closedloop.rule_closed_loop`): an LQR gain ``(1, 4, 14)``,
        an H-infinity design's ``(R, 4, 18)``. None: the passive car.
    input_corner : str
        The corner whose road moves (FR, FL, RR, RL); the other three are held at zero.
    fmin_hz, fmax_hz : float
        The range (Hz), log-spaced.
    points : int
        The number of frequencies.
    names : sequence of str, optional
        One name per loop (default ``passive``, or ``rule 1`` ... ``rule R``).
    rules : ndarray, optional
        (R, 4) premises of the rules, recorded with the response (a design's ``rules``).

    Returns
    -------
    FrequencyResponse

    Raises
    ------
    ParameterError
        A bad range, point count, corner, gain shape, ``names``/``rules`` of the wrong length, or
        a closed loop that is not stable (it has no frequency response).
    SimulationError
        A response that is not a finite number.

    Examples
    --------
    >>> import numpy as np
    >>> fr = frequency_response(None, fmin_hz=0.01, fmax_hz=30.0, points=50)
    >>> fr.loops, fr.magnitude.shape
    (('passive',), (1, 50, 12))
    >>> # near DC the body over FR follows 3/4 of a road lift at FR (the other three wheels stay down)
    >>> round(float(fr.magnitude[0, 0, 0] / (2 * np.pi * 0.01) ** 2), 3)
    0.75
    """
    if vehicle is not None:
        check_type("vehicle", vehicle, VehicleParams)
    fmin, fmax, n = check_frequency_options(fmin_hz, fmax_hz, points, input_corner)
    G = np.zeros((1, 4, 14)) if gains is None else check_array("gains", gains, finite=False)
    if G.ndim != 3:
        raise ParameterError(f"gains: shape {G.shape}; must be (rules, 4, 14 or 18)")
    n_loops = G.shape[0]
    labels = tuple(names) if names is not None else (
        ("passive",) if gains is None else tuple(f"rule {j}" for j in range(1, n_loops + 1)))
    if len(labels) != n_loops:
        raise ParameterError(f"names: {len(labels)} given; must be one per loop ({n_loops})")
    if rules is not None and np.shape(rules) != (n_loops, 4):
        raise ParameterError(f"rules: shape {np.shape(rules)}; must be ({n_loops}, 4), one premise per loop")
    freq = np.geomspace(fmin, fmax, n)
    s = 2j * np.pi * freq
    col = CORNERS.index(input_corner)
    mags, phases, poles = [], [], []
    for j in range(n_loops):
        sys = rule_closed_loop(vehicle, G, j + 1, name=labels[j])
        poles.append(closed_loop_poles(sys))
        h = np.asarray(sys.horner(s))[: len(OUTPUTS), col, :].T  # (F, 12): outputs ordered as OUTPUTS
        if not np.all(np.isfinite(h)):
            raise SimulationError(f"closed loop {labels[j]!r}: a frequency response that is not a number")
        mags.append(np.abs(h))
        phases.append(np.degrees(np.unwrap(np.angle(h), axis=0)))
    return FrequencyResponse(freq, input_corner, labels, np.stack(mags), np.stack(phases),
                             None if rules is None else np.asarray(rules, dtype=float), tuple(poles))


def long_table(responses: Mapping[str, FrequencyResponse]) -> dict[str, list[Any]]:
    """Several controllers' responses as one long table: ``controller`` first, then each
    controller's rows of :meth:`FrequencyResponse.table` (``rule`` empty for a single loop).

    Parameters
    ----------
    responses : mapping of str to FrequencyResponse
        Controller name -> its response, in the order the rows are written.

    Returns
    -------
    dict of str to list
        Equal-length columns (:func:`suspension.outputs.write_table`): ``controller``, ``rule``
        (1..R for a fuzzy design's rules, None otherwise), ``frequency_hz``, then each output's
        magnitude and ``<name>_phase_deg``.

    Raises
    ------
    ParameterError
        No responses.

    Examples
    --------
    >>> fr = frequency_response(None, fmin_hz=1.0, fmax_hz=10.0, points=2)
    >>> t = long_table({"passive": fr})
    >>> list(t)[:4], t["controller"], t["rule"]
    (['controller', 'rule', 'frequency_hz', 'body_accel_FR'], ['passive', 'passive'], [None, None])
    """
    if not responses:
        raise ParameterError("responses: none given; give one or more controller -> FrequencyResponse")
    cols: dict[str, list[Any]] = {"controller": [], "rule": []}
    for name, fr in responses.items():
        t = fr.table()
        n = len(t["frequency_hz"])
        cols["controller"] += [name] * n
        cols["rule"] += [int(r) for r in t["rule"]] if "rule" in t else [None] * n
        for k, v in t.items():
            if k != "rule":
                cols.setdefault(k, []).extend(np.asarray(v).tolist())
    return cols
