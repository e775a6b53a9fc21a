"""Flatness-based (link-side) planning for the flexible joint (beyond the paper).

The link angle η is a flat output of the model of eqs. 1-2: every state and the input
follow algebraically from η and its derivatives,

    ϑ = η + (J_l η̈ + Mgl sin η) / K,                      (link equation solved for ϑ)
    τ_m = J_m ϑ̈ + K (ϑ − η) = J_m ϑ̈ + J_l η̈ + Mgl sin η.   (motor equation)

So one plans the *link* motion ``η_d`` and obtains the motor reference ``ϑ_d`` and the
exact feed-forward torque ``τ_ff``; driving the nominal plant with ``τ_ff`` from rest makes
the link follow ``η_d`` exactly and leaves it at rest at ``η_f``: no residual vibration for
any duration ``t_f`` (the price is torque, see :mod:`flexjoint.analysis.robustness`).

How smooth must ``η_d`` be?  ``ϑ_d`` contains ``η̈_d``; ``ϑ̈_d`` (the controller's
reference acceleration, and the ``J_m ϑ̈`` term of ``τ_ff``) contains ``η_d⁽⁴⁾``. For the
motor to start and end *at rest with the static holding torque* (``ϑ̇_d = ϑ̈_d = 0`` and
``τ_ff = Mgl sin η`` at both ends, continuously) we need ``η_d', η_d'', η_d''', η_d⁽⁴⁾``
to vanish at both ends: 5 conditions per end, hence the degree-9 polynomial
``p(τ) = 126τ⁵ − 420τ⁶ + 540τ⁷ − 315τ⁸ + 70τ⁹`` (the lowest degree that does it).
``ϑ_d`` is then C² and ``τ_ff`` continuous; ``ϑ⃛_d`` jumps at the ends (``η⁽⁵⁾ ≠ 0``).
"""

from __future__ import annotations

import math

import numpy as np

from flexjoint.errors import check_positive, check_real
from flexjoint.models.params import JointParams
from flexjoint.trajectories.base import Trajectory
from flexjoint.trajectories.polynomial import PolynomialTrajectory

__all__ = ["FLAT_LINK_COEFFICIENTS", "FlatnessTrajectory"]

#: normalised degree-9 rest-to-rest link plan: p(0)=0, p(1)=1, p'..p'''' = 0 at both ends
FLAT_LINK_COEFFICIENTS = np.array(
    [0.0, 0.0, 0.0, 0.0, 0.0, 126.0, -420.0, 540.0, -315.0, 70.0]
)


def _series_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Product of two truncated Taylor series (coefficients along axis 0)."""
    n = a.shape[0]
    out = np.zeros(np.broadcast_shapes(a.shape, b.shape))
    for k in range(n):
        for j in range(k + 1):
            out[k] = out[k] + a[j] * b[k - j]
    return out


def _sin_derivatives(eta_derivs: np.ndarray) -> np.ndarray:
    """Time derivatives of ``sin η(t)`` from those of ``η`` (rows 0..n), exactly.

    Uses truncated Taylor-series arithmetic: with ``η(t+h) = a0 + u(h)``,
    ``sin(a0 + u) = sin a0 cos u + cos a0 sin u`` and ``u`` has no constant term.
    """
    n = eta_derivs.shape[0] - 1
    fact = np.array([math.factorial(k) for k in range(n + 1)], dtype=float)
    fact = fact.reshape((n + 1,) + (1,) * (eta_derivs.ndim - 1))
    a = eta_derivs / fact
    u = a.copy()
    u[0] = 0.0
    power = np.zeros_like(a)
    power[0] = 1.0
    sin_u = np.zeros_like(a)
    cos_u = np.zeros_like(a)
    cos_u[0] = 1.0
    for m in range(1, n + 1):
        power = _series_mul(power, u)
        term = power / math.factorial(m)
        if m % 2 == 1:
            sin_u += (-1.0) ** ((m - 1) // 2) * term
        else:
            cos_u += (-1.0) ** (m // 2) * term
    s = np.sin(a[0]) * cos_u + np.cos(a[0]) * sin_u
    return s * fact


class FlatnessTrajectory(Trajectory):
    """Motor reference ``ϑ_d`` of a flatness-based link plan (with ``η_d`` and ``τ_ff``).

    Parameters
    ----------
    t_f : float
        Duration of the link motion [s], > 0.
    eta0, etaf : float
        Initial and final *link* angles [rad].
    params : JointParams
        Nominal plant parameters used to invert the dynamics.

    Notes
    -----
    ``evaluate`` returns the *motor* angle ``ϑ_d`` (incl. the gravity term) and its
    derivatives up to order 4; ``start``/``end`` are the motor angles holding the link at
    rest at ``eta0``/``etaf`` (eq. 18). :attr:`link` is ``η_d`` (a
    :class:`PolynomialTrajectory`), :attr:`compensated` the gravity-compensated motor plan
    ``ϑ̃_d = ϑ_d − (Mgl/K) sin η_d = η_d + (J_l/K) η̈_d`` (the input of the paper's linear
    link model eq. 17, again a polynomial) and :meth:`feedforward_torque` the exact
    ``τ_ff``. The residual transform of ``ϑ̃_d`` (per unit link move, see
    :func:`flexjoint.analysis.robustness.plan_transform`): in eq. 17 with frequency ω it equals
    ``(1 − ω²/ω₀²) G(ω)`` where ``G`` is the transform of ``η_d`` and ``ω₀`` the nominal
    frequency, so it vanishes at ω = ω₀ (exactly) and only there.

    Raises
    ------
    InvalidTypeError
        ``params`` is not a :class:`JointParams`.
    InvalidParameterError
        ``t_f <= 0`` or non-finite angles.

    Examples
    --------
    The paper's joint, link from 0° to 45° in 3 s; the motor ends beyond 45° (it holds the
    link against gravity through the spring, eq. 18):

    >>> import math
    >>> import flexjoint as fj
    >>> p = fj.JointParams.paper()
    >>> plan = fj.FlatnessTrajectory(3.0, 0.0, math.radians(45), params=p)
    >>> round(math.degrees(plan.end), 4)              # motor angle at rest [deg]
    48.3762
    >>> round(float(plan.feedforward_torque(3.0)), 4)  # Mgl sin 45° [N·m]
    7.0711
    """

    max_order = 4

    def __init__(self, t_f: float, eta0: float = 0.0, etaf: float = 1.0, *,
                 params: JointParams):
        if not isinstance(params, JointParams):
            from flexjoint.errors import InvalidTypeError

            raise InvalidTypeError(
                f"params must be a JointParams, got {type(params).__name__}; "
                "pass e.g. JointParams.paper()"
            )
        self._tf = check_positive("t_f", t_f, unit="s")
        self._eta0 = check_real("eta0", eta0)
        self._etaf = check_real("etaf", etaf)
        self.params = params
        self.link = PolynomialTrajectory(FLAT_LINK_COEFFICIENTS, self._tf, self._eta0,
                                         self._etaf)
        p = np.polynomial.Polynomial(FLAT_LINK_COEFFICIENTS)
        beta0_sq = params.K / params.J_l * self._tf**2
        comp = p + p.deriv(2) / beta0_sq
        coeffs = np.zeros(FLAT_LINK_COEFFICIENTS.size)
        coeffs[: comp.coef.size] = comp.coef
        self.compensated = PolynomialTrajectory(coeffs, self._tf, self._eta0, self._etaf)
        g = params.Mgl / params.K
        self._start = self._eta0 + g * math.sin(self._eta0)
        self._end = self._etaf + g * math.sin(self._etaf)

    @property
    def t_f(self) -> float:
        return self._tf

    @property
    def start(self) -> float:
        """Motor angle at rest before the move, η0 + (Mgl/K) sin η0 [rad]."""
        return self._start

    @property
    def end(self) -> float:
        """Motor angle at rest after the move, ηf + (Mgl/K) sin ηf [rad]."""
        return self._end

    @property
    def eta0(self) -> float:
        """Initial link angle [rad]."""
        return self._eta0

    @property
    def etaf(self) -> float:
        """Final link angle [rad]."""
        return self._etaf

    def _evaluate_impl(self, t, order):
        pr = self.params
        eta = self.link.evaluate(t, order + 2)
        sin_d = _sin_derivatives(eta[: order + 1])
        out = eta[: order + 1] + (pr.J_l * eta[2 : order + 3] + pr.Mgl * sin_d) / pr.K
        return out

    def feedforward_torque(self, t) -> np.ndarray:
        """Exact feed-forward motor torque ``τ_ff = J_m ϑ̈_d + K(ϑ_d − η_d)`` [N·m].

        Held at the static holding torque ``Mgl sin η`` outside ``[0, t_f]``.

        Parameters
        ----------
        t : float or array_like
            Times [s].

        Returns
        -------
        numpy.ndarray
            ``τ_ff`` [N·m], the shape of ``t``.

        Examples
        --------
        >>> import math
        >>> import flexjoint as fj
        >>> p = fj.JointParams.paper()
        >>> plan = fj.FlatnessTrajectory(3.0, 0.0, math.radians(45), params=p)
        >>> plan.feedforward_torque([0.0, 3.0, 4.0]).round(4).tolist()   # Mgl sin 45° at rest
        [0.0, 7.0711, 7.0711]
        """
        th = self.evaluate(t, 2)
        eta = self.link(t)
        return self.params.J_m * th[2] + self.params.K * (th[0] - eta)

    def _residual_transform(self, omega) -> np.ndarray:
        """Complex residual of ``ϑ̃_d`` in eq. 17 at ``omega`` [rad/s], per unit *motor* move.

        The residual-transform protocol of
        :func:`flexjoint.analysis.vibration.residual_transform_of`
        normalises by the trajectory's ``end − start`` (here the motor move, which includes
        the gravity term), so the transform of ``ϑ̃_d`` (per unit link move) is rescaled by
        ``(etaf − eta0)/(end − start)``: ``|end − start|·|F|`` is then the link amplitude.
        """
        from flexjoint._polyexp import poly_exp_integral

        c = self.compensated.coefficients
        f = poly_exp_integral(c[1:] * np.arange(1, c.size),
                              np.asarray(omega, dtype=float) * self._tf)
        motor_move = self._end - self._start
        if motor_move == 0.0:  # only when etaf == eta0 (η + (Mgl/K) sin η is increasing)
            return f
        return f * ((self._etaf - self._eta0) / motor_move)

    def __repr__(self) -> str:
        return (f"FlatnessTrajectory(t_f={self._tf!r}, eta0={self._eta0!r}, "
                f"etaf={self._etaf!r}, params={self.params!r})")
