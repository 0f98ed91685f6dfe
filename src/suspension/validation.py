"""One validator for every number the library accepts: :func:`check_number` for a value,
:func:`parse_number` for the text of one (a road spec, a CSV field, a command-line option).

Every refusal is one :class:`~suspension.exceptions.ParameterError` in the project's form
``name = value: must be ...`` (the name as the user wrote it: ``vehicle.sprung_mass_kg``,
``road.height_m``, ``--theta-factor``), raised before any work.

What no number may be, wherever it comes from: a bool; NaN or infinite; beyond a float (a
400-digit integer, ``1e400``); a denormal (subnormal) float, magnitude below 2.2e-308 and not
0, which no physical quantity is and which breaks the linear algebra downstream. Text is read
strictly: plain decimal digits with an optional sign, point and exponent, no ``_`` (Python's
``float("1_0")`` is 10), no ``inf``/``nan`` words, no hexadecimal.

The argument checks of the public API (:func:`check_type`, :func:`check_index`,
:func:`check_path`, :func:`check_callable`) raise
:class:`~suspension.exceptions.ParameterTypeError` (a ``TypeError`` too) for a value of the wrong
kind and :class:`~suspension.exceptions.ParameterError` for a value out of range, each naming the
parameter.
"""

from __future__ import annotations

import math
import numbers
import os
import re
import sys
from collections.abc import Callable
from typing import Any, Literal, overload

from suspension.exceptions import ParameterError, ParameterTypeError

__all__ = ["check_number", "is_number", "is_finite_number", "short_repr", "parse_number", "check_whole_steps",
           "check_type", "check_index", "check_path", "check_callable", "check_count", "FLOAT_MAX", "FLOAT_TINY",
           "MAX_INT_DIGITS", "DECIMAL_TEXT", "NUMBER_RULE", "STEP_RTOL", "checked_init", "check_array"]

#: The largest finite float (about 1.8e308).
FLOAT_MAX = sys.float_info.max
#: The smallest normal float (about 2.2e-308): a nonzero magnitude below it is denormal and refused.
FLOAT_TINY = sys.float_info.min
#: The most digits a whole number written as text may have (a seed, a count, a chunk size: 10^18 is
#: beyond any of them, and far below Python's 4300-digit limit on int() of a string).
MAX_INT_DIGITS = 18
#: What the text of a number must be, in every refusal of :func:`parse_number`.
NUMBER_RULE = ("a number written in decimal (digits, an optional sign, point and exponent, e.g. 0.05 or 1e3),"
               " finite (no inf or nan), with no '_'")
#: Relative slack of :func:`check_whole_steps` (floating point only: 0.3 / 0.001 is 299.99999999999994).
STEP_RTOL = 1e-9

#: The text of a number :func:`parse_number` reads (digits, optional sign, point and exponent).
#: (``nan``/``inf`` are read too, so the refusal says "must be a finite number", naming the value).
DECIMAL_TEXT = re.compile(r"[+-]?(?:(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|(?i:inf|infinity|nan))")
_INTEGER = re.compile(r"[+-]?\d+")


def is_number(value: Any) -> bool:
    """True for a real number that is not a bool: an int, a float, or a numpy integer or float
    scalar (``np.int64(1300)`` is a mass as ``np.float64(1300)`` is).

    Parameters
    ----------
    value : Any
        The value to test.

    Returns
    -------
    bool

    Examples
    --------
    >>> import numpy as np
    >>> is_number(3), is_number(2.5), is_number(True), is_number("3"), is_number(np.int64(3))
    (True, True, False, False, True)
    """
    if isinstance(value, bool) or type(value).__name__ == "bool_":  # numpy's bool is no number either
        return False
    return isinstance(value, numbers.Real) and not isinstance(value, complex)


def _as_float(value: Any) -> float | None:
    """``float(value)``, or None when it has no float (a 400-digit integer overflows)."""
    try:
        return float(value)
    except (OverflowError, ValueError, TypeError):
        return None


def is_finite_number(value: Any) -> bool:
    """True for a number (:func:`is_number`) that is a finite float: not NaN, not infinite, not
    beyond a float's range (an integer of 400 digits is none of these).

    Parameters
    ----------
    value : Any
        The value to test.

    Returns
    -------
    bool

    Examples
    --------
    >>> is_finite_number(2.5), is_finite_number(float("nan")), is_finite_number(None), is_finite_number(10 ** 400)
    (True, False, False, False)
    """
    if not is_number(value):
        return False
    f = _as_float(value)
    return f is not None and math.isfinite(f)


def short_repr(value: Any, limit: int = 60) -> str:
    """``repr`` of a value a user wrote, cut to ``limit`` characters (a matrix would fill a screen);
    a numpy scalar shows as the plain number it holds, an integer too long to show as its length.

    Parameters
    ----------
    value : Any
        The value to show.
    limit : int
        The longest text returned.

    Returns
    -------
    str

    Examples
    --------
    >>> short_repr(list(range(100)), 20)
    '[0, 1, 2, 3, 4, ...'
    >>> import numpy as np
    >>> short_repr(np.float64(0.5))
    '0.5'
    >>> short_repr(10 ** 5000)
    'an integer of 5001 digits'
    """
    if type(value).__module__ == "numpy" and getattr(value, "ndim", None) == 0:
        value = value.item()  # 0.5, not np.float64(0.5): the number the user wrote
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 64:
        digits = len(str(abs(value))) if value.bit_length() < 13000 else int(value.bit_length() * math.log10(2)) + 1
        return f"an integer of {digits} digits"
    try:
        text = repr(value)
    except Exception:  # noqa: BLE001 - an object whose repr fails is still named
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[:limit - 4] + " ..."


def _bounds(lo: float | None, hi: float | None, strict: bool) -> str:
    parts = []
    if lo is not None:
        parts.append(f"{'>' if strict else '>='} {lo:g}")
    if hi is not None:
        parts.append(f"<= {hi:g}")
    return " and ".join(parts)


@overload
def check_number(name: str, value: Any, *, lo: float | None = ..., hi: float | None = ..., strict: bool = ...,
                 integer: bool = ..., unit: str = ..., whole: bool = ...,
                 optional: Literal[False] = ...) -> float: ...


@overload
def check_number(name: str, value: Any, *, lo: float | None = ..., hi: float | None = ..., strict: bool = ...,
                 integer: bool = ..., unit: str = ..., whole: bool = ..., optional: bool = ...) -> float | None: ...


def check_number(name: str, value: Any, *, lo: float | None = None, hi: float | None = None,
                 strict: bool = True, integer: bool = False, unit: str = "",
                 whole: bool = False, optional: bool = False) -> float | None:
    """Check that ``value`` is a finite number within bounds and return it as a float.

    Parameters
    ----------
    name : str
        The name shown in the message, as the user wrote it (``road.height_m``, ``--dt``).
    value : Any
        The value to check; a bool is refused (it is not a quantity), so is a number beyond a
        float (``10 ** 400``) and a denormal one (``1e-320``).
    lo : float, optional
        Lower bound: ``value > lo`` (``>=`` when ``strict`` is False).
    hi : float, optional
        Upper bound, inclusive: ``value <= hi``.
    strict : bool
        Whether ``lo`` itself is refused.
    integer : bool
        Require a whole number (``3.0`` passes; the result is still a float).
    unit : str
        The unit, shown after the bound (``must be > 0 kg``).
    whole : bool
        Say the whole requirement in every refusal (``must be a finite number > 0``) instead of
        only the part that failed (``must be a number (kg)``, ``must be a finite number``,
        ``must be > 0 kg``). Roads and memberships use the whole form, parameter records the
        part form; both are kept because users and tests read them.
    optional : bool
        Accept ``None`` (JSON's null: "not given") and return it; refusals then say
        ``must be null or ...``.

    Returns
    -------
    float or None
        ``float(value)``; ``None`` for ``None`` when ``optional``.

    Raises
    ------
    ParameterError
        ``name = value: must be ...`` naming what is allowed.

    Examples
    --------
    >>> check_number("vehicle.sprung_mass_kg", 1500, lo=0.0, unit="kg")
    1500.0
    >>> check_number("vehicle.sprung_mass_kg", -5.0, lo=0.0, unit="kg")
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: vehicle.sprung_mass_kg = -5.0: must be > 0 kg
    >>> check_number("road.height_m", float("nan"), lo=0.0, whole=True)
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: road.height_m = nan: must be a finite number > 0
    >>> check_number("preset.rho", "1e-4", lo=0.0, whole=True, optional=True)
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: preset.rho = '1e-4': must be null or a finite number > 0
    >>> check_number("vehicle.a_m", 10 ** 400, lo=0.0)
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: vehicle.a_m = an integer of 401 digits: must be a finite number ...
    >>> check_number("vehicle.damper_front_nspm", 1e-320, lo=0.0, strict=False)
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: vehicle.damper_front_nspm = 1e-320: must be 0 or of magnitude >= 2.2e-308 ...
    """
    if optional and value is None:
        return None
    bounds = _bounds(lo, hi, strict)
    ok_number = is_number(value)
    fv = _as_float(value) if ok_number else None
    beyond = ok_number and fv is None or (fv is not None and math.isinf(fv) and not _is_inf(value))
    ok_finite = fv is not None and math.isfinite(fv)
    denormal = ok_finite and fv != 0.0 and abs(fv) < FLOAT_TINY
    ok_integer = not integer or (ok_finite and fv.is_integer())
    ok_bounds = ok_finite and not (lo is not None and (fv <= lo if strict else fv < lo)) \
        and not (hi is not None and fv > hi)
    if ok_number and ok_finite and not denormal and ok_integer and ok_bounds:
        return fv
    pre = f"{name} = {short_repr(value)}: must be {'null or ' if optional else ''}"
    if beyond:
        raise ParameterError(pre + f"a finite number (this one is beyond the range of a float, |x| <= {FLOAT_MAX:.2g})")
    if denormal:
        raise ParameterError(pre + f"0 or of magnitude >= {FLOAT_TINY:.2g} (a denormal float is no physical value)")
    if whole:
        noun = "a finite whole number" if integer else "a finite number"
        must = noun + (f" {bounds}" if bounds else "") + (f" ({unit})" if unit else "")
    elif not ok_number:
        must = f"a number ({unit or 'unitless'})"
    elif not ok_integer and ok_finite:
        must = "a whole number"
    elif not ok_finite:
        must = "a finite number"
    else:
        must = bounds + (f" {unit}" if unit else "")
    raise ParameterError(pre + must)


def _is_inf(value: Any) -> bool:
    """True for a value that is itself infinite (``float('inf')``), not a finite one that overflows."""
    try:
        return math.isinf(value)
    except (OverflowError, TypeError, ValueError):
        return False


def parse_number(name: str, text: Any, *, integer: bool = False) -> float | int:
    """The number a text writes, read strictly, then checked by :func:`check_number` (finite,
    within a float, not denormal).

    Allowed: an optional sign, digits with an optional decimal point, an optional exponent
    (``-0.05``, ``1e3``, ``.5``). Refused: ``_`` between digits (Python's ``float`` reads
    ``1_0`` as 10), hexadecimal, spaces inside, an empty text, and (by :func:`check_number`) the
    values ``inf``/``nan``; for ``integer`` anything but digits, and more than :data:`MAX_INT_DIGITS`
    of them.

    Parameters
    ----------
    name : str
        The name shown in the message (``road.height_m``, ``--duration``, ``road file 'x.csv': line 3``).
    text : str
        The text (surrounding spaces are ignored).
    integer : bool
        Read a whole number (returned as an int).

    Returns
    -------
    float or int

    Raises
    ------
    ParameterError
        ``name = 'text': must be ...``.

    Examples
    --------
    >>> parse_number("road.height_m", " -0.05 "), parse_number("--seed", "3", integer=True)
    (-0.05, 3)
    >>> parse_number("road.height_m", "1_0")
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: road.height_m = '1_0': must be a number written in decimal (digits, ...
    >>> parse_number("x_m", "1e400")
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: x_m = '1e400': must be a finite number (this one is beyond the range ...
    """
    shown = short_repr(text)
    if not isinstance(text, str):
        raise ParameterTypeError(f"{name} = {shown}: must be the text of a number")
    s = text.strip()
    if integer:
        if not _INTEGER.fullmatch(s):
            raise ParameterError(f"{name} = {shown}: must be a whole number (digits and an optional sign, e.g. 3;"
                                 " no '_', point or exponent)")
        if len(s.lstrip("+-")) > MAX_INT_DIGITS:
            raise ParameterError(f"{name} = {short_repr(s[:24] + '...') if len(s) > 24 else shown}: a whole number"
                                 f" of {len(s.lstrip('+-'))} digits; must have at most {MAX_INT_DIGITS}")
        return int(s)
    if not DECIMAL_TEXT.fullmatch(s):
        raise ParameterError(f"{name} = {shown}: must be {NUMBER_RULE}")
    value = float(s)
    if math.isinf(value) and not s.lstrip("+-")[:1].isalpha():  # digits that overflow, not the word inf
        raise ParameterError(f"{name} = {shown}: must be a finite number (this one is beyond the range of a float,"
                             f" |x| <= {FLOAT_MAX:.2g})")
    return check_number(name, value)


def check_whole_steps(duration_s: Any, dt_s: Any, *, duration_name: str = "duration",
                      dt_name: str = "dt") -> int:
    """The number of RK4 steps of a run: ``duration_s`` must be a whole number of steps ``dt_s``
    (to a relative :data:`STEP_RTOL`), so the run ends at the time asked, not a fraction of a step
    after or before it.

    Parameters
    ----------
    duration_s, dt_s : float
        Simulated time and step (s), each a finite number > 0, ``dt_s <= duration_s``.
    duration_name, dt_name : str
        How the message names them (``--duration``, ``study.duration_s``).

    Returns
    -------
    int
        ``round(duration_s / dt_s)``.

    Raises
    ------
    ParameterError
        A bad number, ``dt_s > duration_s``, or a duration that is not a whole number of steps:
        the message names both and the nearest durations that are.

    Examples
    --------
    >>> check_whole_steps(3.0, 1e-3), check_whole_steps(0.3, 1e-3)
    (3000, 300)
    >>> check_whole_steps(0.3, 0.0007)
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: duration = 0.3 s is not a whole number of steps of dt = 0.0007 s ...
    >>> try:
    ...     check_whole_steps(0.3, 0.0007)
    ... except ParameterError as exc:
    ...     print(str(exc).split("; ")[1])
    the nearest durations that are: 0.2996 s (428 steps) or 0.3003 s (429 steps)
    """
    for name, v in ((duration_name, duration_s), (dt_name, dt_s)):
        check_number(name, v, lo=0.0, unit="s", whole=True)
    duration, dt = float(duration_s), float(dt_s)
    if dt > duration:
        raise ParameterError(f"{dt_name} = {dt_s!r}: must not exceed {duration_name} = {duration_s!r}")
    steps = duration / dt
    if not math.isfinite(steps):
        raise ParameterError(f"{duration_name} / {dt_name} = {duration:g} / {dt:g}: too many steps to count")
    n = round(steps)
    if abs(steps - n) > STEP_RTOL * max(1.0, steps):
        lo, hi = math.floor(steps), math.ceil(steps)
        near = [f"{_g(k * dt)} s ({k} steps)" for k in (lo, hi) if k >= 1]
        raise ParameterError(
            f"{duration_name} = {_g(duration)} s is not a whole number of steps of {dt_name} = {_g(dt)} s"
            f" ({steps:.6g} steps); the nearest durations that are: {' or '.join(near)}")
    return int(n)


def _g(x: float) -> str:
    """``x`` in the fewest digits that read back to the same float, up to 12 (0.2996, not 0.29960000000000003)."""
    for digits in range(1, 13):
        text = f"{x:.{digits}g}"
        if float(text) == x:
            return text
    return f"{x:.12g}"


def check_type(name: str, value: Any, kind: type | tuple[type, ...], what: str | None = None) -> Any:
    """Refuse ``value`` unless it is an instance of ``kind``.

    Parameters
    ----------
    name : str
        The parameter, as the caller wrote it (``vehicle``, ``res``).
    value : Any
    kind : type or tuple of types
    what : str, optional
        How the message names what is allowed (default: the types' qualified names).

    Returns
    -------
    Any
        ``value``.

    Raises
    ------
    ParameterTypeError
        ``name = value (a T): must be ...``.

    Examples
    --------
    >>> check_type("name", "lqr", str)
    'lqr'
    >>> check_type("name", 3, str, "a controller name")
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterTypeError: name = 3 (an int): must be a controller name
    """
    if isinstance(value, kind):
        return value
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if what is None:
        what = " or ".join(f"a {k.__module__}.{k.__qualname__}" if k.__module__ != "builtins" else f"a {k.__name__}"
                           for k in kinds)
    raise ParameterTypeError(f"{name} = {short_repr(value)} ({_article(type(value).__name__)}): must be {what}")


def _article(noun: str) -> str:
    return f"{'an' if noun[:1].lower() in 'aeiou' else 'a'} {noun}"


def check_index(name: str, value: Any, n: int, what: str = "scenario") -> int:
    """Refuse an index that is not a whole number in ``0 .. n-1``.

    Parameters
    ----------
    name : str
        The parameter (``i``).
    value : Any
    n : int
        How many there are.
    what : str
        What is counted (``scenario``, ``rule``).

    Returns
    -------
    int

    Raises
    ------
    ParameterTypeError
        Not a whole number (a bool, a float, a string).
    ParameterError
        Out of range.

    Examples
    --------
    >>> check_index("i", 1, 3)
    1
    >>> check_index("i", 5, 3)
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: i = 5: out of range; there are 3 scenarios, 0 to 2
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ParameterTypeError(f"{name} = {short_repr(value)}: must be a whole number, the index of a {what}"
                                 f" (0 to {n - 1})")
    if not 0 <= int(value) < n:
        raise ParameterError(f"{name} = {int(value)}: out of range; there {'is' if n == 1 else 'are'} {n} {what}"
                             f"{'' if n == 1 else 's'}, 0 to {n - 1}")
    return int(value)


def check_count(name: str, value: Any, *, lo: int = 1, hi: int | None = None, what: str = "") -> int:
    """Refuse a count that is not a whole number (an int or a numpy integer, not a bool or a float)
    in ``lo .. hi``.

    Parameters
    ----------
    name : str
    value : Any
    lo, hi : int
        The bounds, inclusive (``hi`` None: no upper bound).
    what : str
        Why the bounds (appended to the message).

    Returns
    -------
    int

    Raises
    ------
    ParameterTypeError, ParameterError

    Examples
    --------
    >>> check_count("workers", 2)
    2
    >>> check_count("workers", 0)
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: workers = 0: must be a whole number >= 1
    """
    rule = f"a whole number >= {lo}" + (f" and <= {hi}" if hi is not None else "") + (f" ({what})" if what else "")
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ParameterTypeError(f"{name} = {short_repr(value)}: must be {rule}")
    if int(value) < lo or (hi is not None and int(value) > hi):
        raise ParameterError(f"{name} = {short_repr(value)}: must be {rule}")
    return int(value)


def check_path(name: str, value: Any) -> Any:
    """Refuse a path argument that is not a ``str`` or ``os.PathLike`` (or is empty).

    Parameters
    ----------
    name : str
    value : Any

    Returns
    -------
    str or PathLike
        ``value``.

    Raises
    ------
    ParameterTypeError
        Not a path.
    ParameterError
        An empty path.

    Examples
    --------
    >>> check_path("path", 3)
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterTypeError: path = 3 (an int): must be a file path (str or os.PathLike)
    """
    if not isinstance(value, (str, os.PathLike)):
        raise ParameterTypeError(f"{name} = {short_repr(value)} ({_article(type(value).__name__)}): must be a file"
                                 " path (str or os.PathLike)")
    if not os.fspath(value):
        raise ParameterError(f"{name} = {value!r}: an empty path; give a file")
    return value


def check_callable(name: str, value: Any, what: str = "a callable") -> Callable[..., Any]:
    """Refuse a value that cannot be called.

    Parameters
    ----------
    name : str
    value : Any
    what : str
        What is expected (``an outer controller, (obs, car) -> (N, 4) forces``).

    Returns
    -------
    callable
        ``value``.

    Raises
    ------
    ParameterTypeError

    Examples
    --------
    >>> check_callable("on_block", 3)
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterTypeError: on_block = 3 (an int): must be a callable
    """
    if not callable(value):
        raise ParameterTypeError(f"{name} = {short_repr(value)} ({_article(type(value).__name__)}): must be {what}")
    return value


def checked_init(cls: type) -> type:
    """Class decorator (above ``@dataclass``): the record's constructor refuses an unknown keyword, a
    missing field or too many arguments with :class:`~suspension.exceptions.ParameterTypeError`
    naming them and the fields it has, instead of Python's bare ``TypeError``.

    Parameters
    ----------
    cls : type
        A class whose ``__init__`` is the one to check (a dataclass's generated one).

    Returns
    -------
    type
        ``cls``, its ``__init__`` wrapped (nothing is done on the normal path).

    Examples
    --------
    >>> from dataclasses import dataclass
    >>> @checked_init
    ... @dataclass
    ... class Rec:
    ...     a: float = 1.0
    >>> Rec(b=2)
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterTypeError: Rec: got an unexpected keyword argument 'b'; its fields are a
    """
    import functools
    import inspect

    from suspension.exceptions import SuspensionError

    init = cls.__init__
    signature = inspect.signature(init)

    @functools.wraps(init)
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        try:
            init(self, *args, **kwargs)
        except TypeError as exc:
            if isinstance(exc, SuspensionError):
                raise
            try:
                signature.bind(self, *args, **kwargs)
            except TypeError as bad:
                names = [p for p in list(signature.parameters)[1:]]
                raise ParameterTypeError(f"{cls.__name__}: {bad}; its fields are {', '.join(names)}") from None
            raise

    cls.__init__ = __init__  # type: ignore[misc]
    return cls


def check_array(name: str, value: Any, *, ndim: int | tuple[int, ...] | None = None,
                shape: tuple[int | None, ...] | None = None, finite: bool = True, min_size: int = 0) -> Any:
    """``value`` as a float ndarray, refused unless it is an array of real numbers of the right
    rank, shape and (``finite``) finite values.

    Parameters
    ----------
    name : str
        The parameter.
    value : array_like
    ndim : int or tuple of int, optional
        The allowed rank(s).
    shape : tuple, optional
        The shape, ``None`` for an axis of any length.
    finite : bool
        Refuse NaN and infinite values.
    min_size : int
        The fewest elements allowed.

    Returns
    -------
    ndarray
        float64.

    Raises
    ------
    ParameterTypeError
        Not an array of real numbers (a string, a ragged list, complex values).
    ParameterError
        Wrong rank or shape, too few elements, a value that is not finite.

    Examples
    --------
    >>> check_array("K", [[1, 2]], shape=(1, 2)).dtype
    dtype('float64')
    >>> check_array("K", "abc", ndim=2)
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterTypeError: K = 'abc': must be an array of real numbers
    >>> check_array("K", [[1, 2]], shape=(4, None))
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: K of shape (1, 2): must have shape (4, any)
    """
    import numpy as np

    try:
        arr = np.asarray(value)
    except (ValueError, TypeError):
        arr = None
    if arr is None or arr.dtype.kind not in "fiu" or isinstance(value, (str, bytes)):
        raise ParameterTypeError(f"{name} = {short_repr(value)}: must be an array of real numbers")
    arr = arr.astype(float)
    if ndim is not None and arr.ndim not in ((ndim,) if isinstance(ndim, int) else ndim):
        raise ParameterError(f"{name} of shape {arr.shape}: must have {ndim if isinstance(ndim, int) else ndim}"
                             " dimension(s)")
    if shape is not None and (arr.ndim != len(shape) or any(s is not None and a != s
                                                            for a, s in zip(arr.shape, shape, strict=True))):
        want = "(" + ", ".join("any" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
        raise ParameterError(f"{name} of shape {arr.shape}: must have shape {want}")
    if arr.size < min_size:
        raise ParameterError(f"{name} of shape {arr.shape}: must hold at least {min_size} value(s)")
    if finite and not np.isfinite(arr).all():
        raise ParameterError(f"{name}: holds a value that is not finite ({float(arr[~np.isfinite(arr)].flat[0])!r});"
                             " every value must be a finite number")
    return arr
