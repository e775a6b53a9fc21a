"""The one definition of the per-run metrics of ``simulate(..., reduce=...)``.

A reduced run keeps a few numbers per run instead of its histories (what bounds a study's
memory). This module is the numpy reference of those numbers: :func:`reduce_result` folds a
full :class:`~flexjoint.simulation.result.SimulationResult` into them, and every compiled
backend that reduces inside its kernel is tested equal to it.

The metrics (:data:`METRICS`, this order)
-----------------------------------------
On the saved output grid ``t_j`` (``j = 0..N``; for a sampled controller the sample instants
``t_k = t0 + k·T_s``, where ``τ_k`` is the torque computed at ``t_k`` and held until
``t_{k+1}``), with ``E = q − θ`` (link minus motor, eq. 4) and ``e1`` the law's position error
(motor side, eq. 3):

``residual_rad``
    ``(max E − min E)/2`` over the grid points with ``t ≥ t_f`` (nan if there are none).
``convergence_time_s``
    ``t_{j+1}`` for the last ``j`` with ``|e1(t_j)| ≥ tol``; ``t0`` if there is none; nan if
    that ``j`` is the last point (the error never settles within the record).
``peak_torque_Nm``
    ``max |τ|`` over the grid.
``max_error_rad``
    ``max |e1|`` over the grid.
``iae_rad_s``
    The trapezoid of ``|e1|`` on the grid (``h (Σ|e1_j| − (|e1_0| + |e1_N|)/2)`` on a grid
    of spacing ``h``).
``chattering_Nm``
    RMS of ``τ_k − τ_{k−1}`` over the pairs with ``t_{k−1} ≥ t_f`` (nan if there are none).

For an n-joint arm each metric is the maximum over the joints of the per-joint value (the
convergence time: the latest joint's, nan if one never settles), except ``iae_rad_s``: the
sum over the joints. A failed run (status ≠ 0) has every metric nan; its ``diverged`` flag is
``status == Status.DIVERGED``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from flexjoint.errors import InvalidParameterError, UnknownOptionError

__all__ = ["METRICS", "METRIC_UNITS", "DEFAULT_TOL", "Reduce", "as_reduce", "reduce_result"]

#: the per-run metrics of ``reduce=``, in the kernels' order
METRICS = ("residual_rad", "convergence_time_s", "peak_torque_Nm", "max_error_rad",
           "iae_rad_s", "chattering_Nm")

#: what each metric measures (for tables and help texts)
METRIC_UNITS = {
    "residual_rad": "residual vibration (max E − min E)/2 after t_f [rad]",
    "convergence_time_s": "time after which |e1| < tol [s]",
    "peak_torque_Nm": "peak |τ_m| [N·m]",
    "max_error_rad": "peak |e1| [rad]",
    "iae_rad_s": "integral of |e1| [rad·s]",
    "chattering_Nm": "RMS of the torque increments after t_f [N·m]",
}

#: default tolerance of ``|e1|`` for the convergence time [rad] (the Monte Carlo study's)
DEFAULT_TOL = 1e-3


class UnknownMetricError(UnknownOptionError):
    """``reduce=`` named a metric that is not one of :data:`METRICS`."""


@dataclass(frozen=True)
class Reduce:
    """What ``simulate(..., reduce=...)`` keeps per run (validated, immutable).

    Attributes
    ----------
    metrics : tuple of str
        Names of :data:`METRICS` (default: all, in that order).
    tol : float
        Tolerance of ``|e1|`` for ``convergence_time_s`` [rad] (default :data:`DEFAULT_TOL`).
    t_f : float or None
        Start of the residual/chattering window [s]; None (default): the reference's ``t_f``
        (per run for a batch of plans).
    """

    metrics: tuple[str, ...] = METRICS
    tol: float = DEFAULT_TOL
    t_f: float | None = None

    def __post_init__(self) -> None:
        names = _metric_names(self.metrics)
        object.__setattr__(self, "metrics", names)
        tol = self.tol
        if isinstance(tol, bool) or not isinstance(tol, (int, float, np.floating, np.integer)) \
                or not math.isfinite(float(tol)) or float(tol) <= 0.0:
            raise InvalidParameterError(
                f"Reduce(tol=...) must be a finite number > 0 rad, got {tol!r}; e.g. tol=1e-3")
        object.__setattr__(self, "tol", float(tol))
        if self.t_f is not None:
            tf = self.t_f
            if isinstance(tf, bool) or not isinstance(tf, (int, float, np.floating,
                                                           np.integer)) \
                    or not math.isfinite(float(tf)):
                raise InvalidParameterError(
                    f"Reduce(t_f=...) must be a finite time [s] or None (the reference's "
                    f"t_f), got {tf!r}")
            object.__setattr__(self, "t_f", float(tf))

    def to_dict(self) -> dict[str, Any]:
        return {"metrics": list(self.metrics), "tol_rad": self.tol, "t_f_s": self.t_f}


def _metric_names(value) -> tuple[str, ...]:
    if isinstance(value, str):
        value = (value,)
    if not isinstance(value, Sequence) or not value:
        raise InvalidParameterError(
            f"reduce= takes None, True, a Reduce or a non-empty sequence of metric names "
            f"({', '.join(METRICS)}), got {value!r}")
    out: list[str] = []
    for name in value:
        if not isinstance(name, str) or name not in METRICS:
            raise UnknownMetricError(
                f"unknown metric {name!r} in reduce=; valid metrics: {', '.join(METRICS)}")
        if name not in out:
            out.append(name)
    return tuple(out)


def as_reduce(value) -> Reduce | None:
    """The :class:`Reduce` of a ``reduce=`` value: None/False (keep the histories), True
    (every metric, default tolerance and window), a :class:`Reduce`, or metric names."""
    if value is None or value is False:
        return None
    if value is True:
        return _DEFAULT
    if isinstance(value, Reduce):
        return value
    return Reduce(metrics=_metric_names(value))


_DEFAULT = Reduce()


def _window_start(result, spec: Reduce, batch: tuple[int, ...]) -> np.ndarray:
    """``t_f`` per run (shape ``batch``): the spec's, else the reference's (per plan)."""
    if spec.t_f is not None:
        return np.full(batch, spec.t_f)
    ref = result.metadata.get("reference")
    refs = ref if isinstance(ref, list) else [ref]
    tfs = []
    for r in refs:
        tf = r.get("t_f_s") if isinstance(r, dict) else None
        if tf is None:
            raise InvalidParameterError(
                "the reference has no t_f: give the residual window as "
                "reduce=Reduce(t_f=...) [s]")
        tfs.append(float(tf))
    if len(tfs) == 1:
        return np.full(batch, tfs[0])
    return np.asarray(tfs, dtype=float).reshape(batch)


def uniform_step(t: np.ndarray) -> float | None:
    """The spacing ``h`` of a uniform grid ``t`` (to rounding), else None."""
    if t.size < 2:
        return None
    h = (t[-1] - t[0]) / (t.size - 1)
    if np.allclose(np.diff(t), h, rtol=1e-9, atol=0.0):
        return float(h)
    return None


def settle_time(t, y, tol: float) -> np.ndarray:
    """``t_{j+1}`` for the last ``j`` with ``|y_j| ≥ tol`` (``t_0`` if none, nan if ``j`` is
    the last point), over the time axis (first) of ``y``; shape ``y.shape[1:]``."""
    t = np.asarray(t, dtype=float)
    n = t.size
    above = np.abs(y) >= tol
    rev = above[::-1]
    last = np.where(rev.any(axis=0), n - 1 - np.argmax(rev, axis=0), -1)
    k = last + 1
    return np.where(k < n, t[np.minimum(k, n - 1)], np.nan)


def window_mask(t, t_f, ndim: int) -> np.ndarray:
    """``t ≥ t_f`` as ``(N, *shape(t_f), 1...)`` broadcastable against ``ndim``-d series."""
    t = np.asarray(t, dtype=float)
    tf = np.asarray(t_f, dtype=float)
    tt = t.reshape((t.size,) + (1,) * tf.ndim)
    m = tt >= tf
    return m.reshape(m.shape + (1,) * (ndim - m.ndim))


def residual_amplitude(t, E, t_f) -> np.ndarray:
    """``(max E − min E)/2`` over ``t ≥ t_f`` (nan where the window is empty)."""
    E = np.asarray(E, dtype=float)
    win = window_mask(t, t_f, E.ndim)
    with np.errstate(invalid="ignore"):
        mx = np.max(np.where(win, E, -np.inf), axis=0)
        mn = np.min(np.where(win, E, np.inf), axis=0)
        return np.where(np.any(win, axis=0), 0.5 * (mx - mn), np.nan)


def trapezoid_abs(t, y) -> np.ndarray:
    """The trapezoid of ``|y|`` over the time axis: ``h (Σ|y_j| − (|y_0| + |y_N|)/2)`` on a
    uniform grid of spacing ``h`` (the kernels' form), the general rule otherwise."""
    t = np.asarray(t, dtype=float)
    a = np.abs(np.asarray(y, dtype=float))
    n = t.size
    if n < 2:
        return np.zeros(a.shape[1:])
    h = uniform_step(t)
    if h is not None:
        return h * (np.sum(a, axis=0) - 0.5 * (a[0] + a[-1]))
    dtt = np.diff(t).reshape((n - 1,) + (1,) * (a.ndim - 1))
    return np.sum(0.5 * (a[1:] + a[:-1]) * dtt, axis=0)


def increment_rms(t, y, t_f) -> np.ndarray:
    """RMS of ``y_k − y_{k−1}`` over the pairs with ``t_{k−1} ≥ t_f`` (nan if none)."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.size < 2:
        return np.full(y.shape[1:], np.nan)
    d = y[1:] - y[:-1]
    pair = window_mask(t[:-1], t_f, y.ndim)
    cnt = np.sum(pair, axis=0)
    with np.errstate(invalid="ignore", over="ignore"):
        ss = np.sum(np.where(pair, d * d, 0.0), axis=0)
        return np.where(cnt > 0, np.sqrt(ss / np.maximum(cnt, 1)), np.nan)


def metrics_from_histories(t, E, e1, tau, t_f, tol: float) -> dict[str, np.ndarray]:
    """Every metric of :data:`METRICS` from histories ``(N, *batch, n)`` on the grid ``t``
    (N,) with the window start ``t_f`` (``batch``-shaped); values ``batch``-shaped."""
    E, e1, tau = (np.asarray(a, dtype=float) for a in (E, e1, tau))
    tf = np.asarray(t_f, dtype=float)
    with np.errstate(invalid="ignore", over="ignore"):
        return {
            "residual_rad": np.max(residual_amplitude(t, E, tf), axis=-1),
            "convergence_time_s": np.max(settle_time(t, e1, tol), axis=-1),
            "peak_torque_Nm": np.max(np.max(np.abs(tau), axis=0), axis=-1),
            "max_error_rad": np.max(np.max(np.abs(e1), axis=0), axis=-1),
            "iae_rad_s": np.sum(trapezoid_abs(t, e1), axis=-1),
            "chattering_Nm": np.max(increment_rms(t, tau, tf), axis=-1),
        }


def reduce_result(result, spec: Reduce | None = None) -> dict[str, np.ndarray]:
    """The metrics ``spec`` asks for (default: all) of a full :class:`SimulationResult`.

    Works for the single joint and n-joint arms, one run or a batch: ``{name: ndarray of
    the batch shape}`` (0-d for one run); a failed run (status ≠ 0) is nan everywhere.
    """
    spec = as_reduce(True if spec is None else spec)
    batch = tuple(result.batch_shape)
    t_f = _window_start(result, spec, batch)
    status = np.broadcast_to(np.asarray(result.status), batch)
    failed = status != 0
    with np.errstate(invalid="ignore"):
        E = result.per_joint("E")
        e1 = result.per_joint("e1")
        tau = result.per_joint("tau")
    allm = metrics_from_histories(result.t, E, e1, tau, t_f, spec.tol)
    out = {}
    for name in spec.metrics:
        v = np.array(allm[name], dtype=float).reshape(batch)
        v[failed] = np.nan
        out[name] = v
    return out
