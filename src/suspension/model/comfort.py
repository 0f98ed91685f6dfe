"""The ISO 2631-1 (1997) Annex A frequency weighting Wk (vertical, seated), in continuous time.

The one definition of the weighting's sections; :mod:`suspension.simulation.metrics` discretizes
it to weight a run's accelerations, :mod:`suspension.design.h2` puts it in the design model of the
comfort rule.
"""

from __future__ import annotations

import numpy as np

__all__ = ["WK_SECTIONS", "wk_sections", "wk_polynomials", "wk_statespace", "wk_gain"]

#: The sections of Wk, each ``(numerator, denominator)`` in s (rad/s), highest power first:
#: band limiting (0.4 Hz high-pass, 100 Hz low-pass, Q = 1/sqrt 2), the acceleration-velocity
#: transition (f3 = f4 = 12.5 Hz, Q4 = 0.63) and the upward step (f5 = 2.37 Hz, Q5 = 0.91,
#: f6 = 3.35 Hz, Q6 = 0.91).
WK_SECTIONS = ("high_pass", "low_pass", "transition", "upward_step")


def wk_sections() -> dict[str, tuple[list[float], list[float]]]:
    """Each section of Wk as ``(num, den)`` polynomials in s (rad/s).

    Returns
    -------
    dict
        Keyed by :data:`WK_SECTIONS`.

    Examples
    --------
    >>> sorted(wk_sections())
    ['high_pass', 'low_pass', 'transition', 'upward_step']
    """
    w = 2 * np.pi
    q1 = 1 / np.sqrt(2)
    w1, w2, w3, w4, w5, w6 = w * 0.4, w * 100.0, w * 12.5, w * 12.5, w * 2.37, w * 3.35
    q4, q5, q6 = 0.63, 0.91, 0.91
    return {
        "high_pass": ([1.0, 0.0, 0.0], [1.0, w1 / q1, w1 ** 2]),
        "low_pass": ([w2 ** 2], [1.0, w2 / q1, w2 ** 2]),
        "transition": ([w4 ** 2 / w3, w4 ** 2], [1.0, w4 / q4, w4 ** 2]),
        "upward_step": ([1.0, w5 / q5, w5 ** 2], [1.0, w6 / q6, w6 ** 2]),
    }


def wk_polynomials(sections: tuple[str, ...] = WK_SECTIONS) -> tuple[np.ndarray, np.ndarray]:
    """The product of the named sections as ``(num, den)`` polynomials in s.

    Parameters
    ----------
    sections : tuple of str
        Which of :data:`WK_SECTIONS` (default all: degree 5 over degree 8).

    Returns
    -------
    num, den : ndarray

    Examples
    --------
    >>> num, den = wk_polynomials()
    >>> len(num) - 1, len(den) - 1
    (5, 8)
    """
    parts = wk_sections()
    num, den = np.array([1.0]), np.array([1.0])
    for name in sections:
        b, a = parts[name]
        num, den = np.polymul(num, b), np.polymul(den, a)
    return num, den


def wk_gain(f_hz: np.ndarray | float, sections: tuple[str, ...] = WK_SECTIONS) -> np.ndarray:
    """``|Wk(j 2 pi f)|`` at the frequencies ``f_hz``.

    Parameters
    ----------
    f_hz : float or ndarray
        Frequencies (Hz).
    sections : tuple of str
        Which sections (default all).

    Returns
    -------
    ndarray

    Examples
    --------
    ISO 2631-1 Table 3 gives 0.482 at 1 Hz, 0.967 at 4 Hz and 1.036 at 8 Hz:

    >>> [round(float(wk_gain(f)), 3) for f in (1, 4, 8)]
    [0.482, 0.967, 1.036]
    """
    num, den = wk_polynomials(sections)
    s = 2j * np.pi * np.asarray(f_hz, dtype=float)
    return np.abs(np.polyval(num, s) / np.polyval(den, s))


def _section_ss(num: list[float], den: list[float]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A proper second-order (or lower) section in controllable canonical form."""
    den = np.asarray(den, dtype=float)
    num = np.concatenate([np.zeros(len(den) - len(num)), np.asarray(num, dtype=float)]) / den[0]
    den = den / den[0]
    n = len(den) - 1
    d = num[0]
    rest = num[1:] - d * den[1:]  # strictly proper part's numerator, highest power first
    A = np.zeros((n, n))
    A[0, :] = -den[1:]
    A[1:, :-1] = np.eye(n - 1)
    B = np.zeros((n, 1))
    B[0, 0] = 1.0
    C = rest[None, :]
    return A, B, C, np.array([[d]])


def wk_statespace(sections: tuple[str, ...] = ("high_pass", "transition", "upward_step")
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Wk (or the named sections) as one single-input single-output state space, sections in series.

    The default leaves out the 100 Hz low-pass, which is far above anything a suspension design
    weights, and whose pole at 2 pi 100 rad/s would only stiffen the design model.

    Parameters
    ----------
    sections : tuple of str
        Which of :data:`WK_SECTIONS`, in order.

    Returns
    -------
    A, B, C, D : ndarray
        ``x' = A x + B a``, ``a_w = C x + D a``.

    Examples
    --------
    >>> import numpy as np
    >>> A, B, C, D = wk_statespace()
    >>> s = 2j * np.pi * 4.0
    >>> h = (C @ np.linalg.solve(s * np.eye(len(A)) - A, B) + D)[0, 0]
    >>> round(float(abs(h)) / float(wk_gain(4.0, ("high_pass", "transition", "upward_step"))), 9)
    1.0
    """
    parts = wk_sections()
    A = np.zeros((0, 0))
    B = np.zeros((0, 1))
    C = np.zeros((1, 0))
    D = np.array([[1.0]])
    for name in sections:
        a, b, c, d = _section_ss(*parts[name])
        # series: the new section's input is the previous output y = C x + D u
        n0, n1 = A.shape[0], a.shape[0]
        A = np.block([[A, np.zeros((n0, n1))], [b @ C, a]])
        B = np.vstack([B, b @ D])
        C = np.hstack([d @ C, c])
        D = d @ D
    return A, B, C, D
