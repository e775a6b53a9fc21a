"""Rest-to-rest polynomial motor plans: HOTP (eqs. 19, 47), quintic, cubic spline of ref. [10].

A plan is ``r(t) = start + (end - start) * p(t / t_f)`` with a *normalised*
polynomial ``p`` (``p(0) = 0``, ``p(1) = 1``) given by ascending coefficients.
"""

from __future__ import annotations

import numpy as np

from flexjoint._polyexp import poly_exp_integral
from flexjoint.errors import check_array, check_positive, check_real
from flexjoint.trajectories.base import Trajectory

__all__ = [
    "PolynomialTrajectory",
    "hotp_coefficients",
    "HOTP",
    "quintic",
    "Cubic",
    "CUBIC_COEFFICIENTS",
    "hotp_monotonic_interval",
]

#: normalised rest-to-rest cubic 3τ² − 2τ³ (C¹ only: p''(0) = 6, p''(1) = −6)
CUBIC_COEFFICIENTS = np.array([0.0, 0.0, 3.0, -2.0])


def hotp_coefficients(eps6):
    """Ascending coefficients ε0..ε6 of eq. 47 for given ε6 (vectorised).

    ε0 = ε1 = ε2 = 0, ε3 = 10 − ε6, ε4 = −15 + 3ε6, ε5 = 6 − 3ε6.

    Parameters
    ----------
    eps6 : float or array_like
        The free coefficient ε6 (dimensionless).

    Returns
    -------
    numpy.ndarray, shape ``(*np.shape(eps6), 7)``
        ε0..ε6 of the normalised plan ``p(τ) = Σ ε_j τ^j`` (dimensionless).

    Examples
    --------
    >>> from flexjoint.trajectories.polynomial import hotp_coefficients
    >>> hotp_coefficients(0.0).tolist()
    [0.0, 0.0, 0.0, 10.0, -15.0, 6.0, 0.0]
    """
    e6 = np.asarray(eps6, dtype=float)
    zero = np.zeros_like(e6)
    return np.stack([zero, zero, zero, 10.0 - e6, -15.0 + 3.0 * e6, 6.0 - 3.0 * e6, e6], axis=-1)


def hotp_monotonic_interval() -> tuple[float, float]:
    """Exact closed interval of ε6 for which the HOTP of eq. 47 is monotonic on [0, t_f].

    Returns ``(-10.0, 10.0)``.

    Derivation. With eq. 47 the normalised plan is
    ``p(τ) = (10 − ε6)τ³ + (−15 + 3ε6)τ⁴ + (6 − 3ε6)τ⁵ + ε6 τ⁶
    = 10τ³ − 15τ⁴ + 6τ⁵ − ε6·τ³(1 − τ)³``, hence

        p'(τ) = 30τ²(1−τ)² − 3ε6[τ²(1−τ)³ − τ³(1−τ)²]
              = τ²(1−τ)²·[30 − 3ε6(1 − 2τ)].

    ``τ²(1−τ)² > 0`` on (0, 1), so ``p' >= 0`` on [0, 1] iff the affine factor
    ``g(τ) = 30 − 3ε6(1 − 2τ)`` is ``>= 0`` on [0, 1]; being affine, iff it is at both
    ends: ``g(0) = 30 − 3ε6 >= 0`` and ``g(1) = 30 + 3ε6 >= 0``, i.e. ``|ε6| <= 10``.
    At ``ε6 = ±10`` the plan is still monotonic (``p'`` has a triple zero at one end);
    for ``ε6 > 10`` it decreases near τ = 0 (``p' ≈ 3(10 − ε6)τ²``), for ``ε6 < −10``
    near τ = 1 (overshoot). The paper's ``0 <= ε6 <= 1`` (after eq. 57) is sufficient
    but far from necessary.

    Returns
    -------
    tuple of float
        ``(-10.0, 10.0)`` (ε6 is dimensionless).

    Examples
    --------
    >>> import flexjoint as fj
    >>> fj.hotp_monotonic_interval()
    (-10.0, 10.0)
    """
    return (-10.0, 10.0)


#: largest magnitude a plan value or derivative may reach (keeps products in the double range)
_MAX_MAGNITUDE = 1e150


def _check_scale(name: str, c: np.ndarray, t_f: float, start: float, end: float,
                 max_order: int) -> None:
    """Reject plans whose values or derivatives up to ``max_order`` would overflow or lose
    all precision (``HOTP(0, 1e-300)``: t_f**k underflows; ``HOTP(0, 3, 1e308, -1e308)``:
    the move overflows). Bound: ``|r^(k)| <= |Δ| Σ|c_j| deg^k / t_f^k`` on [0, t_f]."""
    import math

    from flexjoint.errors import InvalidParameterError

    move = end - start  # may overflow to inf
    if not math.isfinite(move) or max(abs(start), abs(end)) > _MAX_MAGNITUDE:
        raise InvalidParameterError(
            f"{name}: start={start!r}, end={end!r} rad are beyond the meaningful range "
            f"(|angle| <= {_MAX_MAGNITUDE:g} rad, finite move end - start); use angles in rad "
            "of sensible size")
    if move == 0.0:
        return
    deg = max(1, c.size - 1)
    log_base = math.log10(abs(move)) + math.log10(float(np.abs(c).sum()))
    worst_k, worst = 0, log_base
    for k in range(0, min(max_order, deg) + 1):
        lg = log_base + k * (math.log10(deg) - math.log10(t_f))
        if lg > worst:
            worst_k, worst = k, lg
    if worst > math.log10(_MAX_MAGNITUDE):
        # shortest t_f keeping every derivative below the limit
        need = max(
            (10 ** ((log_base + k * math.log10(deg) - math.log10(_MAX_MAGNITUDE)) / k)
             for k in range(1, min(max_order, deg) + 1)), default=0.0)
        hint = ("reduce the coefficients (e.g. eps6) or the move"
                if log_base > math.log10(_MAX_MAGNITUDE) or not need > t_f
                else f"use t_f >= {need:.3g} s")
        raise InvalidParameterError(
            f"{name}(t_f={t_f!r} s, move={move!r} rad): its derivative of order {worst_k} "
            f"would reach ~1e{worst:.0f}, beyond the meaningful double range "
            f"(<= {_MAX_MAGNITUDE:g}); {hint}")


class PolynomialTrajectory(Trajectory):
    """``r(t) = start + (end − start) p(t/t_f)`` for a normalised polynomial ``p``.

    Parameters
    ----------
    coefficients : array_like, shape (n+1,)
        Ascending coefficients of ``p`` (τ = t/t_f, dimensionless). Must satisfy
        p(0) = 0 and p(1) = 1.
    t_f : float
        Duration [s], > 0.
    start, end : float
        Initial and final angle [rad].

    Raises
    ------
    InvalidParameterError
        Fewer than 2 coefficients, ``p(0) != 0`` or ``p(1) != 1``, ``t_f <= 0``, a
        non-finite angle, or a plan whose derivatives would overflow (the message names
        the shortest usable ``t_f``).

    Examples
    --------
    >>> import numpy as np
    >>> from flexjoint.trajectories.polynomial import PolynomialTrajectory
    >>> r = PolynomialTrajectory([0.0, 0.0, 3.0, -2.0], t_f=2.0, start=0.0, end=1.0)
    >>> float(r(1.0)), r.amplitude
    (0.5, 1.0)
    """

    def __init__(self, coefficients, t_f: float, start: float = 0.0, end: float = 1.0):
        c = check_array("coefficients", coefficients, ndim=1)
        if c.size < 2:
            from flexjoint.errors import InvalidParameterError

            raise InvalidParameterError("coefficients must have at least 2 entries (degree >= 1)")
        tol = 1e-9 * max(1.0, float(np.abs(c).sum()))
        if abs(c[0]) > tol or abs(c.sum() - 1.0) > tol:
            from flexjoint.errors import InvalidParameterError

            raise InvalidParameterError(
                f"normalised coefficients must give p(0)=0 and p(1)=1, got p(0)={c[0]!r}, "
                f"p(1)={c.sum()!r}; rescale the polynomial"
            )
        self._c = c
        self._tf = check_positive("t_f", t_f, unit="s")
        self._start = check_real("start", start)
        self._end = check_real("end", end)
        self.max_order = c.size + 1
        _check_scale(type(self).__name__, c, self._tf, self._start, self._end, self.max_order)

    @property
    def coefficients(self) -> np.ndarray:
        """Ascending normalised coefficients of ``p`` (a copy)."""
        return self._c.copy()

    @property
    def t_f(self) -> float:
        """Duration of the motion [s]."""
        return self._tf

    @property
    def start(self) -> float:
        """Initial angle, held for t <= 0 [rad]."""
        return self._start

    @property
    def end(self) -> float:
        """Final angle, held for t >= t_f [rad]."""
        return self._end

    @property
    def amplitude(self) -> float:
        """Move size ``end − start`` [rad]."""
        return self._end - self._start

    def _derivative_coefficients(self, k: int) -> np.ndarray:
        """Ascending coefficients of ``p^{(k)}`` (cached)."""
        cache = self.__dict__.setdefault("_deriv_cache", {0: self._c})
        if k not in cache:
            cache[k] = np.polynomial.polynomial.polyder(self._c, k) if k < self._c.size \
                else np.zeros(1)
        return cache[k]

    def _evaluate_impl(self, t, order):
        tau = t / self._tf
        out = np.empty((order + 1, *np.shape(t)))
        polyval = np.polynomial.polynomial.polyval
        out[0] = self._start + self.amplitude * polyval(tau, self._c)
        for k in range(1, order + 1):
            out[k] = self.amplitude * polyval(tau, self._derivative_coefficients(k)) \
                / self._tf**k
        return out

    def _residual_transform(self, omega: float) -> complex:
        """Closed-form ``(1/Δ)∫₀^{t_f} r'(t) e^{−iωt} dt = ∫₀¹ p'(τ) e^{−iωt_f τ} dτ``.

        The residual-vibration protocol of
        :func:`flexjoint.analysis.vibration.residual_transform_of`
        (exact, see :mod:`flexjoint._polyexp`). ``omega`` in rad/s.
        """
        d = np.polynomial.polynomial.polyder(self._c)
        return complex(poly_exp_integral(d, float(omega) * self._tf))

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(t_f={self._tf!r}, start={self._start!r}, "
                f"end={self._end!r})")


class HOTP(PolynomialTrajectory):
    """Higher-order (6th-degree) trajectory plan of eq. 19 with the constraints of eq. 47.

    ``r(t) = start + (end − start) p(t/t_f)`` with
    ``p(τ) = (10 − ε6)τ³ + (−15 + 3ε6)τ⁴ + (6 − 3ε6)τ⁵ + ε6 τ⁶``: rest to rest with zero
    velocity and acceleration at both ends. ``eps6 = 0`` gives the quintic
    10τ³ − 15τ⁴ + 6τ⁵ (:func:`quintic`); the plan is monotonic for ``|eps6| <= 10``
    (:func:`hotp_monotonic_interval`).

    Parameters
    ----------
    eps6 : float
        The free coefficient ε6 (dimensionless; the paper's PSO optimum is 0.0039761,
        :func:`flexjoint.optimize_hotp` finds this run's).
    t_f : float
        Duration of the motion [s], > 0.
    start : float, default 0.0
        Initial motor angle η0 [rad] (held for t <= 0).
    end : float, default 1.0
        Final motor angle η_f [rad] (held for t >= t_f).

    Attributes
    ----------
    eps6 : float
        The coefficient ε6.
    t_f, start, end, amplitude : float
        Duration [s], initial and final angle and the move ``end − start`` [rad].
    coefficients : numpy.ndarray
        ε0..ε6 (:func:`hotp_coefficients`).

    Raises
    ------
    InvalidParameterError
        ``t_f <= 0`` or not finite, a non-finite ``eps6``/angle, or a plan too short for
        its move (its derivatives would overflow; the message names the shortest ``t_f``).

    See Also
    --------
    quintic, Cubic
    flexjoint.hotp_residual : its residual vibration in closed form (eq. 45 corrected).
    flexjoint.optimize_hotp : PSO of (ε6, t_f).

    Notes
    -----
    Methods (from :class:`flexjoint.Trajectory`): ``evaluate(t, order=2)`` returns the
    angle and its derivatives ``(order + 1, *t.shape)`` [rad, rad/s, rad/s², ...];
    calling the plan, ``plan(t)``, the angle only. Degrees belong to the command line: convert with
    ``math.radians``.

    Examples
    --------
    The paper's section-4.1 Case 1 move, 5° to 45° in 2.928 s:

    >>> import math
    >>> import flexjoint as fj
    >>> plan = fj.HOTP(0.0039761, 2.928, start=math.radians(5), end=math.radians(45))
    >>> round(math.degrees(plan(1.464)), 3)  # half-way in time (25.0 for the quintic)
    24.998
    >>> pos, vel, acc = plan.evaluate([0.0, 2.928])  # rad, rad/s, rad/s²
    >>> bool(abs(vel).max() < 1e-12 and abs(acc).max() < 1e-12)  # at rest at both ends
    True
    """

    def __init__(self, eps6: float, t_f: float, start: float = 0.0, end: float = 1.0):
        self.eps6 = check_real("eps6", eps6)
        super().__init__(hotp_coefficients(self.eps6), t_f, start, end)

    def __repr__(self) -> str:
        return (f"HOTP(eps6={self.eps6!r}, t_f={self.t_f!r}, start={self.start!r}, "
                f"end={self.end!r})")


def quintic(t_f: float, start: float = 0.0, end: float = 1.0) -> HOTP:
    """The quintic rest-to-rest plan 10τ³ − 15τ⁴ + 6τ⁵ (HOTP with ε6 = 0).

    Parameters
    ----------
    t_f : float
        Duration [s], > 0.
    start, end : float
        Initial and final angle [rad].

    Returns
    -------
    HOTP
        ``HOTP(0.0, t_f, start, end)``.

    Raises
    ------
    InvalidParameterError
        As :class:`HOTP`.

    Examples
    --------
    >>> import flexjoint as fj
    >>> fj.quintic(3.0, 0.0, 1.0)
    HOTP(eps6=0.0, t_f=3.0, start=0.0, end=1.0)
    """
    return HOTP(0.0, t_f, start, end)


class Cubic(PolynomialTrajectory):
    """Rest-to-rest cubic of ref. [10] (Fig. 7): p = 3τ² − 2τ³; acceleration jumps at the ends.

    Zero velocity at both ends but an acceleration step of ``6 (end − start) / t_f²`` at
    t = 0 and back at t_f (infinite jerk): the plan the paper's HOTP is compared with.

    Parameters
    ----------
    t_f : float
        Duration [s], > 0.
    start, end : float
        Initial and final angle [rad].

    Raises
    ------
    InvalidParameterError
        ``t_f <= 0``, non-finite angles.

    Examples
    --------
    >>> import flexjoint as fj
    >>> c = fj.Cubic(2.0, 0.0, 1.0)
    >>> float(c.evaluate(0.0)[2])     # acceleration at t = 0 [rad/s²]: 6 / t_f²
    1.5
    """

    def __init__(self, t_f: float, start: float = 0.0, end: float = 1.0):
        super().__init__(CUBIC_COEFFICIENTS, t_f, start, end)
