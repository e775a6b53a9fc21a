"""Exceptions and boundary validation used by every public entry point.

Every error names the argument, the offending value, the admissible range and
a fix. All exceptions subclass built-ins (``ValueError``/``TypeError``/
``RuntimeError``) so callers can catch them generically.
"""

from __future__ import annotations

import difflib
import functools
import inspect
import math
import warnings
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

__all__ = [
    "FlexjointError",
    "InvalidParameterError",
    "InvalidTypeError",
    "UnknownOptionError",
    "UnknownKeywordError",
    "SimulationDivergedError",
    "DoubtfulSettingWarning",
    "DeprecatedOptionWarning",
    "check_finite_result",
    "check_real",
    "check_positive",
    "check_in_range",
    "check_int",
    "check_bounds",
    "check_array",
    "reject_unknown",
    "warn_doubtful",
    "suggest_keywords",
]


class FlexjointError(Exception):
    """Base class of every exception raised deliberately by flexjoint.

    Examples
    --------
    >>> import flexjoint as fj
    >>> try:
    ...     fj.Planar2Links(m1=-2.0)
    ... except fj.FlexjointError as exc:    # any deliberate flexjoint error
    ...     print(type(exc).__name__, "-", exc)
    InvalidParameterError - Planar2Links.m1 must be > 0 kg, got -2.0 kg; pass a positive value
    """


class InvalidParameterError(FlexjointError, ValueError):
    """A value is outside its admissible range (or not finite).

    Also a ``ValueError``; the message names the value, the limit and the fix.

    Examples
    --------
    >>> import flexjoint as fj
    >>> fj.JointParams(K=-1.0, J_m=1.0, J_l=8.0, Mgl=10.0)
    Traceback (most recent call last):
        ...
    flexjoint.errors.InvalidParameterError: JointParams.K must be > 0 N·m/rad, got -1.0 N·m/rad;
    pass a positive value
    """


class InvalidTypeError(FlexjointError, TypeError):
    """A value has the wrong type.

    Also a ``TypeError``.

    Examples
    --------
    >>> import flexjoint as fj
    >>> fj.JointParams(K="stiff", J_m=1.0, J_l=8.0, Mgl=10.0)
    Traceback (most recent call last):
        ...
    flexjoint.errors.InvalidTypeError: JointParams.K must be a real number, got str 'stiff';
    pass a finite float such as 1.0
    """


class UnknownOptionError(FlexjointError, ValueError):
    """An unknown keyword option or configuration key was given.

    Also a ``ValueError``; the message suggests the closest valid name.

    Examples
    --------
    >>> import flexjoint as fj
    >>> fj.ElasticJointArm.from_robot("planar2").replace(KK=[1.0, 1.0])
    Traceback (most recent call last):
        ...
    flexjoint.errors.UnknownOptionError: unknown key 'KK' in ElasticJointArm.replace;
    did you mean 'K'?
    """


class UnknownKeywordError(UnknownOptionError, TypeError):
    """An unknown keyword argument was passed to a constructor (also a ``TypeError``,
    which is what Python raises for it natively).

    Examples
    --------
    >>> import flexjoint as fj
    >>> try:
    ...     fj.JointParams(K=1.0, J_m=1.0, J_l=8.0, Mgl=10.0, Kk=2.0)
    ... except TypeError as exc:
    ...     print(type(exc).__name__, "-", exc)
    UnknownKeywordError - unknown key 'Kk' in JointParams(); did you mean 'K'?
    """


class SimulationDivergedError(FlexjointError, RuntimeError):
    """A simulation produced a non-finite or out-of-bound state or control.

    Also a ``RuntimeError``.

    Parameters
    ----------
    message : str
        What diverged, when, and what to change.
    time : float, optional
        Simulation time of the divergence [s], if known.
    quantity : str, optional
        Name of the diverged quantity (e.g. ``"state"``), if known.

    Examples
    --------
    >>> import flexjoint as fj
    >>> err = fj.SimulationDivergedError("state not finite at t = 0.12 s", time=0.12,
    ...                                  quantity="state")
    >>> err.time, err.quantity, isinstance(err, RuntimeError)
    (0.12, 'state', True)
    """

    def __init__(self, message: str, *, time: float | None = None, quantity: str | None = None):
        super().__init__(message)
        self.time = time
        self.quantity = quantity


class DoubtfulSettingWarning(UserWarning):
    """A legal but doubtful setting (e.g. the paper's own xi = 0.55 outside (0, 1/e)).

    Examples
    --------
    >>> import warnings
    >>> import flexjoint as fj
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     _ = fj.FixedTimeNTSMC(xi=0.55)
    >>> [w.category.__name__ for w in caught]
    ['DoubtfulSettingWarning']
    """


class DeprecatedOptionWarning(FutureWarning):
    """A deprecated spelling of an option, key or value that is still accepted for one
    release (``--initial-condition``, ``kind = "fixed_time"``); the message names the new one.

    Examples
    --------
    >>> import warnings
    >>> import flexjoint as fj
    >>> issubclass(fj.DeprecatedOptionWarning, FutureWarning)
    True
    >>> with warnings.catch_warnings():
    ...     warnings.simplefilter("error", fj.DeprecatedOptionWarning)  # make them errors
    """


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return repr(value)
    return repr(value)


def check_real(name: str, value: Any) -> float:
    """Return ``value`` as a finite float or raise with an actionable message.

    Parameters
    ----------
    name : str
        The argument's name, used in the message.
    value : Any
        A real number (int, float, numpy scalar or 0-d array; not bool).

    Returns
    -------
    float

    Raises
    ------
    InvalidTypeError
        Not a real number.
    InvalidParameterError
        Not finite, or an integer beyond the double range.

    Examples
    --------
    >>> from flexjoint.errors import check_real
    >>> check_real("t_f", 3)
    3.0
    >>> check_real("t_f", float("nan"))
    Traceback (most recent call last):
        ...
    flexjoint.errors.InvalidParameterError: t_f must be finite, got nan; pass a finite number
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        if isinstance(value, np.ndarray) and value.shape == ():
            value = value.item()
        else:
            raise InvalidTypeError(
                f"{name} must be a real number, got {type(value).__name__} {_fmt(value)}; "
                f"pass a finite float such as 1.0"
            )
    try:
        v = float(value)
    except OverflowError:  # an int beyond the double range (10**400)
        digits = len(str(abs(int(value)))) if abs(int(value)) < 10**5000 else "> 5000"
        raise InvalidParameterError(
            f"{name} must be a finite number, got an integer of {digits} digits (beyond the "
            f"double range, about 1.8e308); pass a number of sensible size") from None
    if not math.isfinite(v):
        raise InvalidParameterError(f"{name} must be finite, got {v!r}; pass a finite number")
    return v


def check_finite_result(name: str, value: Any, *, hint: str = "") -> Any:
    """Return ``value`` if every number in it is finite, else raise
    :class:`InvalidParameterError` naming ``name`` (no silent NaN/inf from valid-looking
    input: a non-finite result means the inputs left the double range).

    Parameters
    ----------
    name : str
        The argument's name, used in the message.
    value : Any
        A computed result (number or array; non-float values pass unchanged).
    hint : str
        Appended to the message (the fix).

    Returns
    -------
    Any
        ``value`` itself.

    Raises
    ------
    InvalidParameterError
        A NaN or infinity in ``value``.

    Examples
    --------
    >>> from flexjoint.errors import check_finite_result
    >>> check_finite_result("residual", 0.25)
    0.25
    """
    arr = np.asarray(value)
    if arr.dtype.kind in "fc" and not np.all(np.isfinite(arr)):
        raise InvalidParameterError(
            f"{name} is not finite ({'nan' if np.isnan(arr).any() else 'inf'}): the inputs "
            f"leave the double-precision range{'; ' + hint if hint else ''}")
    return value


def check_positive(name: str, value: Any, *, unit: str = "") -> float:
    """Finite and strictly positive.

    Parameters
    ----------
    name : str
        The argument's name, used in the message.
    value : Any
        A real number.
    unit : str
        Unit shown in the message (e.g. ``"s"``).

    Returns
    -------
    float

    Raises
    ------
    InvalidParameterError
        ``value <= 0`` or not finite (:class:`InvalidTypeError` if not a number).

    Examples
    --------
    >>> from flexjoint.errors import check_positive
    >>> check_positive("t_f", 0.0, unit="s")
    Traceback (most recent call last):
        ...
    flexjoint.errors.InvalidParameterError: t_f must be > 0 s, got 0.0 s; pass a positive value
    """
    v = check_real(name, value)
    if v <= 0.0:
        u = f" {unit}" if unit else ""
        raise InvalidParameterError(
            f"{name} must be > 0{u}, got {v!r}{u}; pass a positive value"
        )
    return v


def check_in_range(
    name: str,
    value: Any,
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = True,
    hi_open: bool = True,
    unit: str = "",
    hint: str = "",
) -> float:
    """Finite and inside the interval given by ``lo``/``hi`` (open by default).

    Parameters
    ----------
    name : str
        The argument's name, used in the message.
    value : Any
        A real number.
    lo, hi : float, optional
        The bounds (``None``: unbounded on that side).
    lo_open, hi_open : bool
        Exclude the bound itself (default ``True``).
    unit : str
        Unit shown in the message.
    hint : str
        The fix in the message (default: "choose a value in ...").

    Returns
    -------
    float

    Raises
    ------
    InvalidParameterError
        Outside the interval or not finite.

    Examples
    --------
    >>> from flexjoint.errors import check_in_range
    >>> check_in_range("xi", 0.3, 0.0, 1.0)
    0.3
    >>> check_in_range("xi", 1.0, 0.0, 1.0)
    Traceback (most recent call last):
        ...
    flexjoint.errors.InvalidParameterError: xi must lie in (0.0, 1.0), got 1.0;
    choose a value in (0.0, 1.0)
    """
    v = check_real(name, value)
    bad = False
    if lo is not None and (v < lo or (lo_open and v == lo)):
        bad = True
    if hi is not None and (v > hi or (hi_open and v == hi)):
        bad = True
    if bad:
        left = "(" if lo_open else "["
        right = ")" if hi_open else "]"
        lo_s = "-inf" if lo is None else repr(lo)
        hi_s = "inf" if hi is None else repr(hi)
        u = f" {unit}" if unit else ""
        fix = hint or f"choose a value in {left}{lo_s}, {hi_s}{right}"
        raise InvalidParameterError(
            f"{name} must lie in {left}{lo_s}, {hi_s}{right}{u}, got {v!r}{u}; {fix}"
        )
    return v


def check_int(name: str, value: Any, *, minimum: int = 1) -> int:
    """An integer (not bool) >= ``minimum``.

    Parameters
    ----------
    name : str
        The argument's name, used in the message.
    value : Any
        An int, numpy integer or integral float.
    minimum : int
        Smallest admissible value.

    Returns
    -------
    int

    Raises
    ------
    InvalidTypeError
        Not an integer.
    InvalidParameterError
        Below ``minimum``.

    Examples
    --------
    >>> from flexjoint.errors import check_int
    >>> check_int("n_particles", 20.0)
    20
    """
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise InvalidTypeError(
                f"{name} must be an integer >= {minimum}, got {type(value).__name__} {value!r}"
            )
    v = int(value)
    if v < minimum:
        raise InvalidParameterError(
            f"{name} must be an integer >= {minimum}, got {v}; pass at least {minimum}"
        )
    return v


def check_bounds(name: str, bounds: Any, *, unit: str = "") -> tuple[float, float]:
    """A pair (LO, HI) of finite floats with LO < HI.

    Parameters
    ----------
    name : str
        The argument's name, used in the message.
    bounds : Any
        A pair of real numbers.
    unit : str
        Unit shown in the message.

    Returns
    -------
    tuple of float
        ``(lo, hi)``.

    Raises
    ------
    InvalidParameterError
        Not a pair, not finite, or ``LO >= HI``.

    Examples
    --------
    >>> from flexjoint.errors import check_bounds
    >>> check_bounds("tf_bounds", [1, 3], unit="s")
    (1.0, 3.0)
    """
    try:
        lo, hi = bounds
    except (TypeError, ValueError):
        raise InvalidParameterError(
            f"{name} must be a pair (LO, HI), got {bounds!r}; pass two numbers LO < HI"
        ) from None
    lo = check_real(f"{name}[0] (LO)", lo)
    hi = check_real(f"{name}[1] (HI)", hi)
    if not lo < hi:
        u = f" {unit}" if unit else ""
        raise InvalidParameterError(
            f"{name} must satisfy LO < HI, got LO={lo!r}{u}, HI={hi!r}{u}; swap or widen them"
        )
    return lo, hi


def check_array(
    name: str, value: Any, *, ndim: int | None = None, shape_last: int | None = None
) -> np.ndarray:
    """A finite float array (optionally of given ndim / trailing size).

    Parameters
    ----------
    name : str
        The argument's name, used in the message.
    value : array_like
        Real numbers.
    ndim : int, optional
        Required number of dimensions.
    shape_last : int, optional
        Required length of the last axis.

    Returns
    -------
    numpy.ndarray
        ``value`` as a float array.

    Raises
    ------
    InvalidTypeError
        Not convertible to a float array.
    InvalidParameterError
        Wrong ``ndim`` or trailing length, or a non-finite entry (its index is named).

    Examples
    --------
    >>> from flexjoint.errors import check_array
    >>> check_array("q", [0, 1], shape_last=2)
    array([0., 1.])
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidTypeError(
            f"{name} must be an array of real numbers, got {type(value).__name__}"
        ) from None
    if ndim is not None and arr.ndim != ndim:
        raise InvalidParameterError(
            f"{name} must have {ndim} dimension(s), got shape {arr.shape}"
        )
    if shape_last is not None and (arr.ndim == 0 or arr.shape[-1] != shape_last):
        raise InvalidParameterError(
            f"{name} must have a trailing axis of length {shape_last}, got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise InvalidParameterError(
            f"{name} must be finite, got {arr[tuple(bad)]!r} at index {tuple(int(i) for i in bad)}"
        )
    return arr


def reject_unknown(given: Mapping[str, Any] | Iterable[str], allowed: Iterable[str],
                   *, context: str = "options", _error: type = UnknownOptionError) -> None:
    """Raise :class:`UnknownOptionError` naming the first unknown key and a close match.

    Parameters
    ----------
    given : Mapping or Iterable of str
        The keys given (a dict's keys are used).
    allowed : Iterable of str
        The valid keys.
    context : str
        Where the keys came from, used in the message.

    Raises
    ------
    UnknownOptionError
        A key of ``given`` not in ``allowed``.

    Examples
    --------
    >>> from flexjoint.errors import reject_unknown
    >>> reject_unknown({"alpa": 0.5}, ["alpha", "xi"], context="[controller]")
    Traceback (most recent call last):
        ...
    flexjoint.errors.UnknownOptionError: unknown key 'alpa' in [controller]; did you mean 'alpha'?
    """
    allowed = list(allowed)
    for key in given:
        if key not in allowed:
            close = difflib.get_close_matches(str(key), allowed, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else (
                f"; allowed: {', '.join(sorted(allowed))}" if allowed else ""
            )
            raise _error(f"unknown key {key!r} in {context}{hint}")


def warn_doubtful(message: str, *, stacklevel: int = 3) -> None:
    """Emit a :class:`DoubtfulSettingWarning`.

    Parameters
    ----------
    message : str
        What is doubtful and why.
    stacklevel : int
        ``stacklevel`` of :func:`warnings.warn` (3: the caller of the checking function).

    Examples
    --------
    >>> import warnings
    >>> from flexjoint.errors import DoubtfulSettingWarning, warn_doubtful
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     warn_doubtful("xi = 0.55 is outside (0, 1/e)")
    >>> caught[0].category is DoubtfulSettingWarning
    True
    """
    warnings.warn(message, DoubtfulSettingWarning, stacklevel=stacklevel)


def suggest_keywords(cls):
    """Class decorator: unknown keyword arguments to ``cls(...)`` raise
    :class:`UnknownKeywordError` naming the key and the closest valid one
    ("unknown key 'alpa' in FixedTimeNTSMC(); did you mean 'alpha'?") instead of Python's
    bare ``TypeError``. Apply it outside ``@dataclass``.

    Parameters
    ----------
    cls : type
        The class (its ``__init__`` is wrapped in place).

    Returns
    -------
    type
        ``cls``.

    Examples
    --------
    >>> from dataclasses import dataclass
    >>> from flexjoint.errors import UnknownKeywordError, suggest_keywords
    >>> @suggest_keywords
    ... @dataclass
    ... class Gains:
    ...     alpha: float = 0.5
    >>> try:
    ...     Gains(alpa=0.6)
    ... except UnknownKeywordError as exc:
    ...     print(exc)
    unknown key 'alpa' in Gains(); did you mean 'alpha'?
    """
    init = cls.__init__
    params = inspect.signature(init).parameters
    names = [n for n, p in params.items()
             if n != "self" and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]
    if any(p.kind is p.VAR_KEYWORD for p in params.values()):
        return cls  # accepts arbitrary keywords: nothing to check

    @functools.wraps(init)
    def __init__(self, *args, **kwargs):
        if kwargs:
            reject_unknown(kwargs, names, context=f"{cls.__name__}()", _error=UnknownKeywordError)
        init(self, *args, **kwargs)

    cls.__init__ = __init__
    return cls
