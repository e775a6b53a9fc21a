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
    Returns shape ``(*np.shape(eps6), 7)``.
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
    """
    return (-10.0, 10.0)


class PolynomialTrajectory(Trajectory):
    """``r(t) = start + (end − start) p(t/t_f)`` for a normalised polynomial ``p``.

    Parameters
    ----------
    coefficients : array_like, shape (n+1,)
        Ascending coefficients of ``p`` (τ = t/t_f). Must satisfy p(0)=0, p(1)=1.
    t_f : float
        Duration [s], > 0.
    start, end : float
        Initial and final angle [rad].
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

    @property
    def coefficients(self) -> np.ndarray:
        """Ascending normalised coefficients of ``p`` (a copy)."""
        return self._c.copy()

    @property
    def t_f(self) -> float:
        return self._tf

    @property
    def start(self) -> float:
        return self._start

    @property
    def end(self) -> float:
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

    ``eps6 = 0`` gives the quintic 10τ³ − 15τ⁴ + 6τ⁵.
    """

    def __init__(self, eps6: float, t_f: float, start: float = 0.0, end: float = 1.0):
        self.eps6 = check_real("eps6", eps6)
        super().__init__(hotp_coefficients(self.eps6), t_f, start, end)

    def __repr__(self) -> str:
        return (f"HOTP(eps6={self.eps6!r}, t_f={self.t_f!r}, start={self.start!r}, "
                f"end={self.end!r})")


def quintic(t_f: float, start: float = 0.0, end: float = 1.0) -> HOTP:
    """The quintic rest-to-rest plan (HOTP with ε6 = 0)."""
    return HOTP(0.0, t_f, start, end)


class Cubic(PolynomialTrajectory):
    """Rest-to-rest cubic of ref. [10] (Fig. 7): p = 3τ² − 2τ³; acceleration jumps at the ends."""

    def __init__(self, t_f: float, start: float = 0.0, end: float = 1.0):
        super().__init__(CUBIC_COEFFICIENTS, t_f, start, end)
