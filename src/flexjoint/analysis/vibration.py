"""Residual vibration of the link after a rest-to-rest motor plan (paper section 3.1).

Definition
----------
With the gravity term of eq. 18 the link obeys eq. 17, ``η̈ = ω²(ϑ̃ − η)`` with
``ω = √(K/J_l)``. For a motor plan ``ϑ̃(t) = η0 + Δ·p(t/t_f)`` (``Δ = ηf − η0``)
and the link at rest at ``η0`` at ``t = 0``, the link oscillates about ``ηf``
after ``t_f`` with amplitude ``|Δ|·A``, where the *normalised* amplitude is

    A(β) = |F(β)|,   F(β) = ∫₀¹ p'(τ) e^{−iβτ} dτ,     β = ω t_f.          (*)

Proof (Duhamel): ``η(t) = ϑ̃(t) − ∫₀ᵗ cos ω(t−s) ϑ̃'(s) ds`` satisfies eq. 17 with
``η(0) = η0`` and ``η̇(0) = 0``; it gives ``η̇/ω = ∫₀ᵗ sin ω(t−s) ϑ̃'(s) ds``. For
``t ≥ t_f`` (``ϑ̃' = 0`` there)

    η(t) − ηf = −Δ·Re(e^{iωt} F),     η̇(t)/ω = Δ·Im(e^{iωt} F),

so the oscillation about ηf has amplitude ``|Δ|·|F|``. This replaces the garbled
eqs. 39-45 (see docs/paper-errata.md); the paper's eq. 45 is kept *only* as
:func:`eq45_literal` for the errata table.

The HOTP in closed form
-----------------------
With ``u = τ − 1/2`` the HOTP of eq. 47 is ``p = 10τ³ − 15τ⁴ + 6τ⁵ − ε6·τ³(1−τ)³`` and
``p'(τ) = τ²(1−τ)²·(30 − 3ε6(1 − 2τ))``. The quintic part of ``p'`` is even in ``u``
and the ε6 part is odd, so ``F = e^{−iβ/2}·(R0(β) − i ε6 S1(β))`` with real

    R0 = 15 j₂(k)/k²,   S1 = (3/2) j₃(k)/k²,   k = β/2

(``j_n`` spherical Bessel functions) and therefore

    A(ε6, t_f)² = R0² + ε6²·S1².                                           (**)

Consequences: for *every* t_f the minimum over ε6 is at ε6 = 0 (the quintic), and the
global minima A = 0 are exactly the zeros of j₂(ω t_f / 2) (see
:func:`quintic_zero_times`). (**) is used as an independent check in the tests; the
implementation evaluates (*) exactly for any polynomial with :func:`poly_exp_integral`
(finite by-parts sum for ``|β| >= 2``, power series below).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from flexjoint._polyexp import PolyExpBasis, poly_exp_integral
from flexjoint.errors import (
    InvalidParameterError,
    InvalidTypeError,
    check_array,
    check_in_range,
    check_positive,
    warn_doubtful,
)
from flexjoint.models.params import JointParams

__all__ = [
    "poly_exp_integral",
    "residual_transform",
    "residual_amplitude_coefficients",
    "hotp_residual",
    "cubic_residual",
    "ResidualVibration",
    "residual_transform_of",
    "residual_vibration",
    "residual_response",
    "simulate_residual",
    "eq45_literal",
    "quintic_zero_times",
]


def _poly_derivative(c: np.ndarray) -> np.ndarray:
    """Ascending coefficients of the derivative along the last axis."""
    n = c.shape[-1]
    if n <= 1:
        return np.zeros(c.shape[:-1] + (1,), dtype=c.dtype)
    return c[..., 1:] * np.arange(1, n, dtype=float)


def _reject_bool(name: str, value) -> None:
    if isinstance(value, (bool, np.bool_)) or (
            isinstance(value, (list, tuple, np.ndarray)) and np.asarray(value).dtype == bool):
        raise InvalidTypeError(f"{name} must be a real number or array, got {value!r}")


def _positive_array(name: str, value, unit: str) -> np.ndarray:
    """Finite, strictly positive float array (validation of the vectorised entry points)."""
    _reject_bool(name, value)
    arr = check_array(name, value)
    if arr.size == 0:
        raise InvalidParameterError(f"{name} must not be empty, got {value!r}; pass a value")
    if not np.all(arr > 0.0):
        bad = arr[~(arr > 0.0)].ravel()[0]
        raise InvalidParameterError(
            f"{name} must be > 0 {unit} (every element), got {float(bad)!r} {unit}; "
            "pass positive values"
        )
    return arr


def _beta(omega: np.ndarray, t_f: np.ndarray) -> np.ndarray:
    """``ω·t_f`` for validated positive arrays; raise if the product overflows."""
    with np.errstate(over="ignore"):
        beta = omega * t_f
    if not np.all(np.isfinite(beta)):
        raise InvalidParameterError(
            "omega·t_f overflows to infinity (omega in rad/s, t_f in s); pass physically "
            "meaningful values (e.g. omega < 1e6 rad/s, t_f < 1e6 s)"
        )
    return beta


def residual_transform(coefficients, beta):
    """Complex residual ``F(β) = ∫₀¹ p'(τ) e^{−iβτ} dτ`` of a normalised plan ``p``.

    ``|F|`` is the normalised residual amplitude; ``F`` is linear in the coefficients.
    ``coefficients`` has shape ``(..., n+1)`` (ascending), ``beta = ω t_f`` broadcasts
    against ``coefficients.shape[:-1]``.
    """
    c = np.asarray(coefficients, dtype=float)
    return poly_exp_integral(_poly_derivative(c), beta)


def residual_amplitude_coefficients(coefficients, omega, t_f):
    """Normalised residual amplitude ``A`` (per unit move) of a polynomial plan.

    Parameters
    ----------
    coefficients : array_like, shape (..., n+1)
        Ascending coefficients of the normalised plan ``p`` (p(0)=0, p(1)=1).
    omega : float or array_like
        Joint frequency ω = √(K/J_l) [rad/s].
    t_f : float or array_like
        Plan duration [s].

    Returns
    -------
    ndarray
        ``A = |F(ω t_f)|`` [-] per unit move, shape
        ``broadcast(coefficients.shape[:-1], omega, t_f)``.

    Raises
    ------
    InvalidParameterError
        Non-finite coefficients, or ``omega``/``t_f`` not finite and > 0.

    Examples
    --------
    >>> import flexjoint as fj
    >>> omega = fj.JointParams.paper().omega                 # √(120/8) rad/s
    >>> fj.residual_amplitude_coefficients([0, 0, 0, 10, -15, 6], omega, [2.0, 3.0])
    array([0.28681118, 0.0033579 ])
    """
    c = check_array("coefficients", coefficients)
    if c.ndim == 0:
        raise InvalidParameterError("coefficients must have a trailing coefficient axis, got "
                                    "a scalar; pass e.g. [0, 0, 3, -2]")
    beta = _beta(_positive_array("omega", omega, "rad/s"), _positive_array("t_f", t_f, "s"))
    return np.abs(residual_transform(c, beta))


# HOTP coefficients are affine in ε6: p = p_quintic + ε6 · (−τ³ + 3τ⁴ − 3τ⁵ + τ⁶)
_Q_QUINTIC = np.array([0.0, 0.0, 0.0, 10.0, -15.0, 6.0, 0.0])
_Q_EPS6 = np.array([0.0, 0.0, 0.0, -1.0, 3.0, -3.0, 1.0])
_Q_HOTP_BASIS = np.stack([_Q_QUINTIC, _Q_EPS6])
_HOTP_TRANSFORM = PolyExpBasis(_poly_derivative(_Q_HOTP_BASIS))  # F0, F1 for many β at once


def hotp_residual(eps6, t_f, omega):
    """Normalised residual amplitude of the HOTP (eq. 47) for arrays of (ε6, t_f) (broadcast).

    Implements the corrected eq. 45, i.e. (*) of the module docstring:
    ``A = |F0(ω t_f) + ε6·F1(ω t_f)|`` where ``F0``, ``F1`` are the transforms of the
    quintic and of the ε6 basis polynomial ``−τ³(1−τ)³``.

    Parameters
    ----------
    eps6 : float or array_like
        Free HOTP coefficient ε6 [-].
    t_f : float or array_like
        Duration [s].
    omega : float or array_like
        ω = √(K/J_l) [rad/s].

    Returns
    -------
    ndarray
        ``A`` per unit move, shape ``broadcast(eps6, t_f, omega)``.

    Raises
    ------
    InvalidParameterError
        Non-finite ``eps6``, or ``t_f``/``omega`` not finite and > 0.

    Examples
    --------
    >>> import flexjoint as fj
    >>> omega = fj.JointParams.paper().omega
    >>> float(fj.hotp_residual(0.0, 3.0, omega))             # ε6 = 0: the quintic, t_f = 3 s
    0.0033579000352869717
    """
    _reject_bool("eps6", eps6)
    eps6 = check_array("eps6", eps6)
    t_f = _positive_array("t_f", t_f, "s")
    omega = _positive_array("omega", omega, "rad/s")
    _beta(omega, t_f)
    return _hotp_residual_unchecked(eps6, t_f, omega)


def _hotp_residual_unchecked(eps6, t_f, omega):
    """:func:`hotp_residual` without validation (swarm objective inside validated bounds)."""
    f = _HOTP_TRANSFORM(np.multiply(omega, t_f))  # (..., 2): F0, F1
    return np.abs(f[..., 0] + eps6 * f[..., 1])


def cubic_residual(t_f, omega):
    """Normalised residual amplitude of the rest-to-rest cubic 3τ² − 2τ³ (vectorised over t_f).

    Equals ``3|j₁(k)|/k`` with ``k = ω t_f / 2`` (j₁ the spherical Bessel function).

    Parameters
    ----------
    t_f : float or array_like
        Duration of the cubic [s], finite and > 0.
    omega : float or array_like
        Joint frequency ω = √(K/J_l) [rad/s], finite and > 0.

    Returns
    -------
    ndarray
        ``A`` [-] per unit move, shape ``broadcast(t_f, omega)``.

    Raises
    ------
    InvalidParameterError
        ``t_f`` or ``omega`` not finite and > 0.

    Examples
    --------
    >>> import flexjoint as fj
    >>> float(fj.cubic_residual(3.0, fj.JointParams.paper().omega))
    0.08608063821639965
    """
    from flexjoint.trajectories.polynomial import CUBIC_COEFFICIENTS

    beta = _beta(_positive_array("omega", omega, "rad/s"), _positive_array("t_f", t_f, "s"))
    return np.abs(residual_transform(CUBIC_COEFFICIENTS, beta))


# ---------------------------------------------------------------------------------------
# trajectory-level API
# ---------------------------------------------------------------------------------------


def _omega_of(params_or_omega) -> float:
    if isinstance(params_or_omega, JointParams):
        return params_or_omega.omega
    return check_positive("omega", params_or_omega, unit="rad/s")


def _check_trajectory(trajectory) -> None:
    for attr in ("t_f", "start", "end", "evaluate"):
        if not hasattr(trajectory, attr):
            raise InvalidTypeError(
                f"trajectory must be a flexjoint Trajectory (with t_f, start, end, evaluate), "
                f"got {type(trajectory).__name__}; build one with e.g. flexjoint.HOTP(eps6, t_f)"
            )


def _move_of(trajectory) -> float:
    move = float(trajectory.end) - float(trajectory.start)
    if move == 0.0:
        raise InvalidParameterError(
            "the residual per unit move is undefined for a zero move (start == end == "
            f"{float(trajectory.start)!r} rad); use a trajectory with end != start"
        )
    return move


def _quadrature_transform(trajectory, omega: float) -> complex:
    """``(1/Δ)∫₀^{t_f} r'(t) e^{−iωt} dt`` by adaptive oscillatory quadrature (QUADPACK QAWO).

    The interval is split at ``trajectory.breakpoints`` (if the class provides such an
    iterable of times, e.g. the switching times of a shaped reference).
    """
    from scipy.integrate import IntegrationWarning, quad

    move = _move_of(trajectory)
    tf = float(trajectory.t_f)
    inner = sorted({float(b) for b in getattr(trajectory, "breakpoints", ()) if 0.0 < b < tf})
    edges = [0.0, *inner, tf]

    def rate(t):
        return float(trajectory.evaluate(t, order=1)[1])

    epsabs = 1e-14 * abs(move)
    re = im = 0.0
    err = 0.0
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", IntegrationWarning)
        for a, b in zip(edges[:-1], edges[1:], strict=True):
            r, er = quad(rate, a, b, weight="cos", wvar=omega, epsabs=epsabs, epsrel=1e-13,
                         limit=400)
            s, es = quad(rate, a, b, weight="sin", wvar=omega, epsabs=epsabs, epsrel=1e-13,
                         limit=400)
            re += r
            im -= s
            err += er + es
    if any(issubclass(w.category, IntegrationWarning) for w in caught):
        warn_doubtful(
            f"numerical quadrature of the residual of {type(trajectory).__name__} reported "
            f"an accuracy problem (error estimate {err / abs(move):.2e} per unit move); "
            "give the trajectory a closed-form _residual_transform or breakpoints"
        )
    return complex(re, im) / move


def residual_transform_of(trajectory, omega) -> complex:
    """Complex residual ``F = (1/Δ)∫₀^{t_f} r'(t) e^{−iωt} dt`` of any trajectory.

    Protocol: if the trajectory's class defines ``_residual_transform(omega) -> complex``
    (normalised by the move ``Δ = end − start``) it is used (closed form, e.g.
    :class:`~flexjoint.PolynomialTrajectory`); otherwise ``r'`` is integrated numerically
    (QUADPACK oscillatory quadrature, split at ``trajectory.breakpoints`` if present).

    Parameters
    ----------
    trajectory : Trajectory
        Rest-to-rest reference, held constant after ``t_f``.
    omega : float
        Joint frequency ω [rad/s], > 0.

    Returns
    -------
    complex
        ``F`` [-] per unit move; ``|F|`` is the normalised residual amplitude.

    Raises
    ------
    InvalidTypeError
        ``trajectory`` is not a trajectory (no ``t_f``, ``start``, ``end``, ``evaluate``).
    InvalidParameterError
        ``omega`` not finite and > 0, a zero move, or a ``_residual_transform`` that returns
        something other than one finite complex number.

    Examples
    --------
    >>> import math
    >>> import flexjoint as fj
    >>> plan = fj.HOTP(0.0, 3.0, start=0.0, end=math.radians(10))
    >>> f = fj.residual_transform_of(plan, fj.JointParams.paper().omega)
    >>> round(abs(f), 10)
    0.0033579
    """
    _check_trajectory(trajectory)
    omega = check_positive("omega", omega, unit="rad/s")
    method = getattr(type(trajectory), "_residual_transform", None)
    if method is not None:
        arr = np.asarray(trajectory._residual_transform(omega), dtype=complex)
        if arr.size != 1:
            raise InvalidParameterError(
                f"{type(trajectory).__name__}._residual_transform({omega!r}) must return one "
                f"complex number, got shape {arr.shape}"
            )
        f = complex(arr.reshape(()))
        if not (math.isfinite(f.real) and math.isfinite(f.imag)):
            raise InvalidParameterError(
                f"{type(trajectory).__name__}._residual_transform({omega!r}) returned {f!r}"
            )
        return f
    return _quadrature_transform(trajectory, omega)


@dataclass(frozen=True)
class ResidualVibration:
    """Residual vibration amplitude of the link about its final position after ``t_f``.

    Attributes
    ----------
    normalized : float
        Amplitude per unit move ``A = |F|`` [-] (what eq. 45 means to compute).
    rad : float
        Amplitude for the trajectory's actual move, ``|Δ|·A`` [rad].
    omega : float
        ω = √(K/J_l) used [rad/s].
    t_f : float
        Duration of the plan [s].
    move_rad : float
        ``Δ = ηf − η0`` [rad].
    method : str
        ``"closed_form"``, ``"quadrature"`` or ``"simulation"`` (``"simulation_gravity"``
        for the full nonlinear plant with the eq. 18 motor).

    Parameters
    ----------
    normalized, rad, omega, t_f, move_rad, method
        The attributes above, in this order (built by :func:`residual_vibration` and
        :func:`simulate_residual`; not validated).

    Examples
    --------
    >>> import math
    >>> import flexjoint as fj
    >>> plan = fj.HOTP(0.0, 3.0, start=0.0, end=math.radians(10))
    >>> rv = fj.residual_vibration(plan, fj.JointParams.paper())
    >>> rv.method, round(rv.normalized, 7), round(rv.deg, 4)
    ('closed_form', 0.0033579, 0.0336)
    """

    normalized: float
    rad: float
    omega: float
    t_f: float
    move_rad: float
    method: str

    @property
    def deg(self) -> float:
        """Amplitude for the actual move [deg]."""
        return math.degrees(self.rad)

    def to_dict(self) -> dict:
        """The attributes and ``deg`` as a JSON-ready dict (keys carry their units).

        Returns
        -------
        dict
            ``residual_amplitude_normalized``, ``residual_amplitude_rad``,
            ``residual_amplitude_deg``, ``omega_rad_s``, ``t_f_s``, ``move_rad``, ``method``.

        Examples
        --------
        >>> import math
        >>> import flexjoint as fj
        >>> plan = fj.quintic(3.0, 0.0, math.radians(45))
        >>> d = fj.residual_vibration(plan, fj.JointParams.paper()).to_dict()
        >>> round(d["residual_amplitude_deg"], 4), d["t_f_s"], d["method"]
        (0.1511, 3.0, 'closed_form')
        """
        return {
            "residual_amplitude_normalized": self.normalized,
            "residual_amplitude_rad": self.rad,
            "residual_amplitude_deg": self.deg,
            "omega_rad_s": self.omega,
            "t_f_s": self.t_f,
            "move_rad": self.move_rad,
            "method": self.method,
        }


def residual_vibration(trajectory, params_or_omega) -> ResidualVibration:
    """Residual vibration of the link after ``trajectory`` (corrected eq. 45).

    Parameters
    ----------
    trajectory : Trajectory
        Motor plan ϑ̃ (eq. 19); the motor command is eq. 18 so the link obeys eq. 17.
    params_or_omega : JointParams or float
        Plant parameters (ω = √(K/J_l)) or ω itself [rad/s].

    Returns
    -------
    ResidualVibration
        ``normalized`` (per unit move), ``rad`` and ``deg`` (for the actual move).

    Raises
    ------
    InvalidTypeError
        ``trajectory`` is not a trajectory.
    InvalidParameterError
        ω not finite and > 0, or a zero move (``start == end``).

    Examples
    --------
    >>> import math
    >>> import flexjoint as fj
    >>> plan = fj.HOTP(0.0, 3.0, start=0.0, end=math.radians(10))
    >>> round(fj.residual_vibration(plan, fj.JointParams.paper()).deg, 4)   # [deg]
    0.0336
    """
    _check_trajectory(trajectory)
    omega = _omega_of(params_or_omega)
    move = _move_of(trajectory)
    closed = getattr(type(trajectory), "_residual_transform", None) is not None
    a = abs(residual_transform_of(trajectory, omega))
    return ResidualVibration(
        normalized=a, rad=abs(move) * a, omega=omega, t_f=float(trajectory.t_f),
        move_rad=move, method="closed_form" if closed else "quadrature",
    )


def residual_response(trajectory, params_or_omega, t) -> np.ndarray:
    """Link deviation ``η(t) − ηf`` [rad] for ``t >= t_f`` (closed form, eq. 17 + eq. 18).

    ``η(t) − ηf = −Δ·Re(e^{iωt} F)``; see the module docstring.

    Parameters
    ----------
    trajectory : Trajectory
        Motor plan ϑ̃ (eq. 19), rest-to-rest.
    params_or_omega : JointParams or float
        Plant parameters (ω = √(K/J_l)) or ω itself [rad/s].
    t : array_like
        Absolute times [s]; every entry ``>= t_f`` (during the motion use a simulation).

    Returns
    -------
    ndarray
        ``η(t) − ηf`` [rad], the shape of ``t``.

    Raises
    ------
    InvalidTypeError
        ``trajectory`` is not a trajectory.
    InvalidParameterError
        A time before ``t_f``, ω not finite and > 0, or a zero move.

    Examples
    --------
    >>> import math
    >>> import flexjoint as fj
    >>> plan = fj.HOTP(0.0, 3.0, start=0.0, end=math.radians(10))
    >>> fj.residual_response(plan, fj.JointParams.paper(), [3.0, 3.5])
    array([5.21527800e-04, 6.31806566e-05])
    """
    _check_trajectory(trajectory)
    omega = _omega_of(params_or_omega)
    t = check_array("t", t)
    tf = float(trajectory.t_f)
    if t.size and float(t.min()) < tf:
        raise InvalidParameterError(
            f"t must be >= t_f = {tf!r} s (residual phase), got min(t) = {float(t.min())!r} s; "
            "shift the times or simulate the motion phase with simulate_residual"
        )
    move = _move_of(trajectory)
    f = residual_transform_of(trajectory, omega)
    return -move * np.real(np.exp(1j * omega * t) * f)


def simulate_residual(trajectory, params: JointParams, *, gravity: bool = False,
                      rtol: float = 1e-12, atol: float = 1e-14,
                      method: str = "DOP853") -> ResidualVibration:
    """Numerical reference for the residual vibration (scipy ``solve_ivp``).

    Integrates, exactly up to ``t_f``, from the link at rest at ``η0``:

    * ``gravity=False``: eq. 17, ``η̈ = ω²(ϑ̃ − η)``;
    * ``gravity=True``: the full nonlinear link equation of eq. 2,
      ``J_l η̈ = K(ϑ − η) − Mgl sin η``, with an ideal motor that follows eq. 18,
      ``ϑ = ϑ̃ + (Mgl/K) sin η``.

    After ``t_f`` the motor holds ``ϑ̃ = ηf`` (plus the eq. 18 gravity term), so the link
    obeys ``η̈ = ω²(ηf − η)`` and the amplitude is ``√((η − ηf)² + (η̇/ω)²)`` at ``t_f``.
    The state is integrated in normalised form ``y = (η − η0)/Δ``.

    Parameters
    ----------
    trajectory : Trajectory
        Motor plan ϑ̃ (eq. 19), rest-to-rest [rad].
    params : JointParams
        Plant parameters (K [N·m/rad], J_l [kg·m²], Mgl [N·m]).
    gravity : bool
        Integrate the nonlinear plant with the eq. 18 motor instead of eq. 17.
    rtol, atol : float
        ``solve_ivp`` tolerances (``atol`` on the normalised state).
    method : str
        ``solve_ivp`` method (``"DOP853"``, ``"Radau"``, ``"RK45"``, ...).

    Returns
    -------
    ResidualVibration
        ``method`` is ``"simulation"`` or ``"simulation_gravity"``.

    Raises
    ------
    InvalidTypeError
        ``trajectory`` is not a trajectory, ``params`` not a JointParams, ``gravity`` not a
        bool.
    InvalidParameterError
        ``rtol`` outside [0, 1], ``atol`` not > 0, or a zero move.

    Examples
    --------
    >>> import math
    >>> import flexjoint as fj
    >>> plan = fj.HOTP(0.0, 3.0, start=0.0, end=math.radians(10))
    >>> round(fj.simulate_residual(plan, fj.JointParams.paper()).normalized, 9)
    0.0033579
    """
    from scipy.integrate import solve_ivp

    _check_trajectory(trajectory)
    if not isinstance(params, JointParams):
        raise InvalidTypeError(
            f"params must be a JointParams, got {type(params).__name__}; "
            "use flexjoint.JointParams.paper()"
        )
    if not isinstance(gravity, bool):
        raise InvalidTypeError(f"gravity must be True or False, got {gravity!r}")
    rtol = check_in_range("rtol", rtol, 0.0, 1.0)
    atol = check_positive("atol", atol)
    move = _move_of(trajectory)
    eta0 = float(trajectory.start)
    tf = float(trajectory.t_f)
    w2 = params.omega**2

    if gravity:
        from flexjoint.models.plant import link_acceleration

        k, jl, mgl = params.K, params.J_l, params.Mgl

        def rhs(t, y):
            r = float(trajectory.evaluate(t, order=0)[0])
            eta = eta0 + move * y[0]
            theta = r + mgl / k * math.sin(eta)  # eq. 18, ideal motor
            return (y[1], link_acceleration(eta, theta, k, jl, mgl) / move)
    else:

        def rhs(t, y):
            p = (float(trajectory.evaluate(t, order=0)[0]) - eta0) / move
            return (y[1], w2 * (p - y[0]))

    sol = solve_ivp(rhs, (0.0, tf), np.array([0.0, 0.0]), method=method, rtol=rtol, atol=atol)
    if not sol.success:  # pragma: no cover - scipy failure path
        from flexjoint.errors import SimulationDivergedError

        raise SimulationDivergedError(f"solve_ivp failed: {sol.message}", time=float(sol.t[-1]))
    y, yd = sol.y[0, -1], sol.y[1, -1]
    a = math.hypot(y - 1.0, yd / params.omega)
    return ResidualVibration(
        normalized=a, rad=abs(move) * a, omega=params.omega, t_f=tf, move_rad=move,
        method="simulation_gravity" if gravity else "simulation",
    )


# ---------------------------------------------------------------------------------------
# the paper's eq. 45, literally (errata only)
# ---------------------------------------------------------------------------------------


def eq45_literal(eps6, t_f, omega, *, reading: str = "printed"):
    """The paper's eq. 45 exactly as printed, with ε0..ε6 from eq. 47 (errata only).

    **Never use this as an objective**: it is wrong (see docs/paper-errata.md). Reading
    of the print: with

    * ``a = 2ε2/(t_f²ω²) − 24ε4/(t_f⁴ω⁴)`` and
      ``b = −ε1/(t_f ω) + 6ε3/(t_f³ω³) − 120ε5/(t_f⁵ω⁵)`` (the C1, C2 of eq. 40),
    * ``X = Σ₀⁵εᵢ + cos(ωt_f)·a − sin(ωt_f)·b + Σ₀⁵εᵢ − 20ε5/(t_f²ω²) − 12ε4/(t_f²ω²)
      − 6ε3/(t_f²ω²) + 120ε5/(t_f⁴ω⁴) − 2ε2/(t_f²ω²) + 24ε4/(t_f⁴ω⁴)``,
    * ``Y = t_f(2ε2/t_f² − 24ε4/(t_f⁴ω²)) − 2ε2/t_f² + t_f²(3ε3/t_f³ − 60ε5/(t_f⁵ω²))
      + ε1/t_f + 4ε4/t_f + 5ε5/t_f − 6ε3/(ω²t_f²) + 120ε5/(ω⁴t_f⁴)
      − ω sin(ωt_f)(2ε2/(t_f²ω²) − 24ε4/(t_f⁴ω²)) − ω cos(ωt_f)·b``,

    the print reads ``A² = (X² + Y²)/ω²`` (one fraction bar under both squares). The
    function returns ``A = √((X² + Y²)/ω²)`` (``reading="printed"``) or, with
    ``reading="first_line"``, the charitable ``A = √(X² + Y²/ω²)`` suggested by the first
    line of eq. 45 (``A² = (η_tf − 1)² + (η̇_tf/ω)²``). Vectorised over (ε6, t_f, ω).

    Parameters
    ----------
    eps6 : float or array_like
        Free HOTP coefficient ε6 [-].
    t_f : float or array_like
        Duration [s], finite and > 0.
    omega : float or array_like
        ω = √(K/J_l) [rad/s], finite and > 0.
    reading : {"printed", "first_line"}
        Which reading of the print (see above).

    Returns
    -------
    ndarray
        The printed formula's "amplitude" [-], shape ``broadcast(eps6, t_f, omega)``.

    Raises
    ------
    InvalidParameterError
        An unknown ``reading``, non-finite ``eps6``, or ``t_f``/``omega`` not finite and > 0.

    Examples
    --------
    >>> import flexjoint as fj
    >>> omega = fj.JointParams.paper().omega
    >>> round(float(fj.eq45_literal(0.0, 3.0, omega)), 6)    # the true value is 0.0033579
    0.544215
    """
    if reading not in ("printed", "first_line"):
        raise InvalidParameterError(
            f"reading must be 'printed' or 'first_line', got {reading!r}"
        )
    _reject_bool("eps6", eps6)
    e6 = check_array("eps6", eps6)
    tf = _positive_array("t_f", t_f, "s")
    w = _positive_array("omega", omega, "rad/s")
    _beta(w, tf)
    e0 = e1 = e2 = np.zeros_like(e6)
    e3 = 10.0 - e6
    e4 = -15.0 + 3.0 * e6
    e5 = 6.0 - 3.0 * e6
    s5 = e0 + e1 + e2 + e3 + e4 + e5
    c, s = np.cos(w * tf), np.sin(w * tf)
    a = 2 * e2 / (tf**2 * w**2) - 24 * e4 / (tf**4 * w**4)
    b = -e1 / (tf * w) + 6 * e3 / (tf**3 * w**3) - 120 * e5 / (tf**5 * w**5)
    x = (s5 + c * a - s * b + s5
         - 20 * e5 / (tf**2 * w**2) - 12 * e4 / (tf**2 * w**2) - 6 * e3 / (tf**2 * w**2)
         + 120 * e5 / (tf**4 * w**4) - 2 * e2 / (tf**2 * w**2) + 24 * e4 / (tf**4 * w**4))
    y = (tf * (2 * e2 / tf**2 - 24 * e4 / (tf**4 * w**2)) - 2 * e2 / tf**2
         + tf**2 * (3 * e3 / tf**3 - 60 * e5 / (tf**5 * w**2))
         + e1 / tf + 4 * e4 / tf + 5 * e5 / tf
         - 6 * e3 / (w**2 * tf**2) + 120 * e5 / (w**4 * tf**4)
         - w * s * (2 * e2 / (tf**2 * w**2) - 24 * e4 / (tf**4 * w**2))
         - w * c * b)
    if reading == "first_line":
        return np.sqrt(x**2 + (y / w) ** 2)
    return np.sqrt((x**2 + y**2) / w**2)


# ---------------------------------------------------------------------------------------
# exact zeros of the quintic residual
# ---------------------------------------------------------------------------------------


def _quintic_real(beta):
    """Signed real ``R0(β) = e^{iβ/2}·F0(β)`` of the quintic (``|R0| = A(0, t_f)``)."""
    beta = np.asarray(beta, dtype=float)
    f = residual_transform(_Q_QUINTIC, beta)
    return np.real(np.exp(0.5j * beta) * f)


def quintic_zero_times(omega, t_max: float) -> np.ndarray:
    """Durations ``t_f ∈ (0, t_max]`` at which the quintic (ε6 = 0) has zero residual [s].

    By (**) of the module docstring these are the global minima ``A = 0`` of the HOTP
    residual over (ε6, t_f): ``t_f = 2 j_{2,n} / ω`` with ``j_{2,n}`` the zeros of the
    spherical Bessel function j₂ (5.7635, 9.0950, 12.3229, ...). Computed by bracketing the
    sign changes of ``R0`` and refining with Brent's method (to machine precision).

    Parameters
    ----------
    omega : float
        ω [rad/s], > 0.
    t_max : float
        Largest duration considered [s], > 0.

    Returns
    -------
    ndarray
        The zero-residual durations [s], ascending.

    Raises
    ------
    InvalidParameterError
        ``omega`` or ``t_max`` not finite and > 0.

    Examples
    --------
    >>> import flexjoint as fj
    >>> fj.quintic_zero_times(fj.JointParams.paper().omega, 6.0).round(4)
    array([2.9762, 4.6966])
    """
    from scipy.optimize import brentq

    omega = check_positive("omega", omega, unit="rad/s")
    t_max = check_positive("t_max", t_max, unit="s")
    b_max = omega * t_max
    grid = np.linspace(1e-3, b_max, max(64, int(b_max * 20)))
    r = _quintic_real(grid)
    roots = []
    for i in np.nonzero(np.sign(r[:-1]) * np.sign(r[1:]) < 0)[0]:
        roots.append(brentq(lambda b: float(_quintic_real(b)), grid[i], grid[i + 1],
                            xtol=1e-15, rtol=4 * np.finfo(float).eps))
    return np.asarray(roots) / omega
