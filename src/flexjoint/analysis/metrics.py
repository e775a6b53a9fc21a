"""Tracking-performance metrics of a closed-loop run (section 4.2 and issue 3).

Every function takes plain arrays (time axis first, any trailing batch axes) so it also
works on batched :class:`~flexjoint.SimulationResult` arrays. Times in s, angles in
rad. "Never happened" is reported as ``None`` (scalar input) or ``nan`` inside arrays for
batched input, so JSON output stays finite; :func:`tracking_metrics` always returns ``None``.
Input series must be finite (NaN/inf raise :class:`~flexjoint.errors.InvalidParameterError`
naming the index; they never turn into a silent "never").

The numbers come from the one definition of the per-run metrics,
:mod:`flexjoint.simulation.reduce` (what ``simulate(..., reduce=...)`` and the studies keep):
this module validates the arrays and delegates (convergence/settling time, residual
amplitude, IAE). :func:`chattering_index` (total variation of u) is the track command's
index, a different quantity from ``reduce``'s ``chattering_Nm`` (RMS of the torque
increments after t_f).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from flexjoint.errors import InvalidParameterError, check_array, check_positive, check_real
from flexjoint.simulation import reduce as _reduce

__all__ = [
    "first_time_below",
    "convergence_time",
    "reaching_time",
    "peak_abs",
    "residual_vibration",
    "chattering_index",
    "iae",
    "tracking_metrics",
]


def _check_values(y, name):
    """A finite float array with at least one sample (NaN/inf are rejected, not 'never')."""
    y = check_array(name, y)
    if y.ndim == 0 or y.shape[0] == 0:
        raise InvalidParameterError(
            f"{name} must be a series with the time axis first, got shape {y.shape}")
    return y


def _check_series(t, y, name):
    t = check_array("t", t, ndim=1)
    y = _check_values(y, name)
    if y.shape[0] != t.size:
        raise InvalidParameterError(
            f"{name} must have the time axis first with {t.size} samples, got shape {y.shape}"
        )
    if t.size >= 2 and np.any(np.diff(t) <= 0):
        raise InvalidParameterError("t must be strictly increasing")
    return t, y


def _scalarise(v):
    """0-d -> float or None (nan -> None); arrays stay arrays (nan = never)."""
    v = np.asarray(v, dtype=float)
    if v.ndim == 0:
        return None if math.isnan(float(v)) else float(v)
    return v


def first_time_below(t, y, tol):
    """First sample time after which ``|y|`` stays ``< tol`` until the end of the record.

    The resolution is the sample spacing.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times [s], strictly increasing.
    y : array_like, shape (N, ...)
        The series (time axis first, any batch axes after), finite; any unit.
    tol : float
        Threshold (the unit of ``y``), > 0.

    Returns
    -------
    float or None or ndarray
        ``t[k]`` [s] for the smallest ``k`` with ``|y[j]| < tol`` for all ``j >= k``;
        ``None`` (``nan`` per batch element) if ``|y[-1]| >= tol`` (never settled within
        the record).

    Raises
    ------
    InvalidParameterError
        Non-finite samples, mismatched lengths, ``t`` not increasing, or ``tol`` <= 0.

    Examples
    --------
    >>> import numpy as np
    >>> from flexjoint import metrics
    >>> t = np.linspace(0.0, 1.0, 11)
    >>> float(metrics.first_time_below(t, 0.1 * np.exp(-5 * t), 0.01))
    0.5
    >>> metrics.first_time_below(t, np.ones(11), 0.5) is None
    True
    """
    t, y = _check_series(t, y, "y")
    tol = check_positive("tol", tol)
    return _scalarise(_reduce.settle_time(t, y, tol))


def convergence_time(t, e1, tol: float = 1e-3):
    """Convergence time of the tracking error: first time after which ``|e1| < tol`` [s].

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times [s].
    e1 : array_like, shape (N, ...)
        Motor tracking error (eq. 3) [rad].
    tol : float
        Tolerance [rad], > 0.

    Returns
    -------
    float or None or ndarray
        The time [s]; ``None`` (``nan`` per batch element) if it never settles within the
        record.

    Raises
    ------
    InvalidParameterError
        As :func:`first_time_below`.

    Examples
    --------
    >>> import numpy as np
    >>> from flexjoint import metrics
    >>> t = np.linspace(0.0, 1.0, 11)
    >>> float(metrics.convergence_time(t, 0.1 * np.exp(-5 * t), tol=0.01))
    0.5
    """
    return first_time_below(t, e1, tol)


def reaching_time(t, s, tol: float = 1e-3):
    """Reaching time of the sliding variable: first time after which ``|s| < tol`` [s].

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times [s].
    s : array_like, shape (N, ...)
        Sliding variable [rad/s].
    tol : float
        Tolerance [rad/s], > 0.

    Returns
    -------
    float or None or ndarray
        The time [s]; ``None`` (``nan`` per batch element) if never reached.

    Raises
    ------
    InvalidParameterError
        As :func:`first_time_below`.

    Examples
    --------
    >>> import numpy as np
    >>> from flexjoint import metrics
    >>> t = np.linspace(0.0, 1.0, 11)
    >>> float(metrics.reaching_time(t, 0.1 * np.exp(-5 * t), tol=0.01))
    0.5
    """
    return first_time_below(t, s, tol)


def peak_abs(y, *, t=None, t_min: float | None = None):
    """``max |y|`` over the record (optionally only for ``t >= t_min``).

    Parameters
    ----------
    y : array_like, shape (N, ...)
        The series (time axis first), finite; any unit.
    t : array_like, shape (N,), optional
        Sample times [s] (needed with ``t_min``).
    t_min : float, optional
        Start of the window [s].

    Returns
    -------
    float or ndarray
        The peak (unit of ``y``), one per batch element.

    Raises
    ------
    InvalidParameterError
        Non-finite samples, mismatched lengths, or ``t_min`` after the end of the record.

    Examples
    --------
    >>> import numpy as np
    >>> from flexjoint import metrics
    >>> t = np.linspace(0.0, 1.0, 11)
    >>> round(float(metrics.peak_abs(0.1 * np.exp(-5 * t), t=t, t_min=0.5)), 6)
    0.008208
    """
    y = _check_values(y, "y")
    if t_min is not None:
        t, y = _check_series(t, y, "y")
        y = y[t >= check_real("t_min", t_min)]
        if y.shape[0] == 0:
            raise InvalidParameterError(f"t_min={t_min!r} s is after the end of the record")
    return _scalarise(np.max(np.abs(y), axis=0))


def residual_vibration(t, E, t_f: float) -> tuple[Any, Any]:
    """Mean and oscillation amplitude of ``E = η - ϑ`` (eq. 4) for ``t >= t_f``.

    The mean is the static deflection (Mgl/K) sin η plus any bias; the amplitude is half
    the peak-to-peak value ``(max E - min E)/2`` [rad] over ``t >= t_f``.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times [s].
    E : array_like, shape (N, ...)
        Deflection ``η − ϑ`` [rad].
    t_f : float
        Start of the residual window [s] (the plan's duration), within the record.

    Returns
    -------
    mean, amplitude : float or ndarray
        [rad], one per batch element.

    Raises
    ------
    InvalidParameterError
        Non-finite samples, mismatched lengths, or no sample at ``t >= t_f``.

    Examples
    --------
    >>> import numpy as np
    >>> from flexjoint import metrics
    >>> t = np.linspace(0.0, 1.0, 11)
    >>> mean, amp = metrics.residual_vibration(t, 0.01 * np.sin(10 * t), 0.5)
    >>> round(float(amp), 6)
    0.009741
    """
    t, E = _check_series(t, E, "E")
    t_f = check_real("t_f", t_f)
    m = t >= t_f
    if not np.any(m):
        raise InvalidParameterError(
            f"t_f={t_f!r} s is after the end of the record ({float(t[-1])!r} s); simulate longer"
        )
    return (_scalarise(E[m].mean(axis=0)),
            _scalarise(_reduce.residual_amplitude(t, E, t_f)))


def chattering_index(u):
    """Total variation ``Σ |u[k+1] - u[k]|`` of the control input (same units as u).

    Depends on the sample spacing for a chattering signal: compare runs at equal dt.

    Parameters
    ----------
    u : array_like, shape (N, ...)
        Control input (time axis first), finite; e.g. u [rad/s²].

    Returns
    -------
    float or ndarray
        The total variation (unit of ``u``), one per batch element.

    Raises
    ------
    InvalidParameterError
        Non-finite or empty ``u``.

    Examples
    --------
    >>> import numpy as np
    >>> from flexjoint import metrics
    >>> float(metrics.chattering_index(np.array([0.0, 1.0, 0.0, 1.0])))
    3.0
    """
    u = _check_values(u, "u")
    return _scalarise(np.sum(np.abs(np.diff(u, axis=0)), axis=0))


def iae(t, e1):
    """Integral of absolute error ``∫ |e1| dt`` [rad·s] (trapezoidal rule).

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times [s].
    e1 : array_like, shape (N, ...)
        Tracking error [rad].

    Returns
    -------
    float or ndarray
        IAE [rad·s], one per batch element.

    Raises
    ------
    InvalidParameterError
        Non-finite samples, mismatched lengths, or ``t`` not increasing.

    Examples
    --------
    >>> import numpy as np
    >>> from flexjoint import metrics
    >>> t = np.linspace(0.0, 1.0, 11)
    >>> round(float(metrics.iae(t, 0.1 * np.exp(-5 * t))), 5)
    0.02028
    """
    t, e1 = _check_series(t, e1, "e1")
    return _scalarise(_reduce.trapezoid_abs(t, e1))


def tracking_metrics(result, t_f: float | None = None, *, tol: float = 1e-3,
                     s_tol: float | None = None) -> dict[str, Any]:
    """The issue-3 metrics of one (unbatched) :class:`~flexjoint.SimulationResult`.

    Parameters
    ----------
    result : SimulationResult
    t_f : float, optional
        Start of the residual-vibration window [s]; defaults to the reference's ``t_f``.
    tol : float
        Tolerance of ``|e1|`` for the convergence time [rad].
    s_tol : float, optional
        Tolerance of ``|s|`` for the reaching time [rad/s]; defaults to ``tol``.

    Returns
    -------
    dict
        ``convergence_time_s``, ``reaching_time_s`` (``None`` = never), ``peak_control_input``
        [rad/s²], ``peak_motor_torque_Nm``, ``residual_vibration_mean_rad``,
        ``residual_vibration_amplitude_rad``, ``chattering_index`` [rad/s²], ``iae``
        [rad·s], ``tol_rad``, ``s_tol``, ``t_f_s``.

    Raises
    ------
    InvalidParameterError
        A batched result, ``tol``/``s_tol`` <= 0, or no ``t_f`` for a reference without one.

    Examples
    --------
    >>> import math
    >>> import flexjoint as fj
    >>> plan = fj.HOTP(0.0, 3.0, start=0.0, end=math.radians(10))
    >>> run = fj.simulate(fj.JointParams.paper(), fj.FixedTimeNTSMC(xi=0.35), plan, (0.0, 4.0))
    >>> m = fj.metrics.tracking_metrics(run, tol=1e-3)
    >>> m["convergence_time_s"], round(m["peak_motor_torque_Nm"], 2)     # starts on the plan
    (0.0, 2.61)
    """
    if result.batch_shape:
        raise InvalidParameterError(
            "tracking_metrics takes one run; index a batched result first (result[i])"
        )
    if t_f is None:
        ref = result.metadata.get("reference", {})
        t_f = ref.get("t_f_s") if isinstance(ref, dict) else None
        if t_f is None:
            raise InvalidParameterError("t_f is required when the reference has no t_f")
    tol = check_positive("tol", tol, unit="rad")
    s_tol = tol if s_tol is None else check_positive("s_tol", s_tol)
    mean, amp = residual_vibration(result.t, result.E, t_f)
    return {
        "convergence_time_s": convergence_time(result.t, result.e1, tol),
        "reaching_time_s": reaching_time(result.t, result.s, s_tol),
        "peak_control_input": peak_abs(result.u),
        "peak_motor_torque_Nm": peak_abs(result.tau),
        "residual_vibration_mean_rad": mean,
        "residual_vibration_amplitude_rad": amp,
        "chattering_index": chattering_index(result.u),
        "iae": iae(result.t, result.e1),
        "tol_rad": tol,
        "s_tol": s_tol,
        "t_f_s": float(t_f),
    }
