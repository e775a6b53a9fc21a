"""Residual vibration: closed form vs independent references (ODE, mpmath, Bessel form)."""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest
from numpy.polynomial import Polynomial
from scipy.integrate import solve_ivp
from scipy.special import spherical_jn

from flexjoint import (
    HOTP,
    Cubic,
    DoubtfulSettingWarning,
    InvalidParameterError,
    InvalidTypeError,
    JointParams,
    Trajectory,
    cubic_residual,
    eq45_literal,
    hotp_residual,
    quintic,
    quintic_zero_times,
    residual_response,
    residual_transform_of,
    residual_vibration,
    simulate_residual,
)
from flexjoint.analysis.vibration import poly_exp_integral, residual_transform
from flexjoint.trajectories import CUBIC_COEFFICIENTS, hotp_coefficients

P = JointParams.paper()
W = P.omega


# ----------------------------------------------------------------- ODE reference (≥ 200 pairs)
def _ode_reference(coeffs, betas):
    """Integrate eq. 17 in τ = t/t_f for many plans at once (DOP853, rtol 1e-13).

    y'' = β²(p(τ) − y), y(0) = y'(0) = 0; amplitude per unit move
    √((y(1) − 1)² + (y'(1)/β)²). ``coeffs`` (N, m), ``betas`` (N,).
    """
    coeffs = np.asarray(coeffs, float)
    b2 = betas**2
    n = len(betas)

    def rhs(tau, y):
        p = np.polynomial.polynomial.polyval(tau, coeffs.T)  # (N,)
        return np.concatenate([y[n:], b2 * (p - y[:n])])

    sol = solve_ivp(rhs, (0.0, 1.0), np.zeros(2 * n), method="DOP853", rtol=1e-13,
                    atol=1e-15)
    assert sol.success
    y, yp = sol.y[:n, -1], sol.y[n:, -1]
    return np.hypot(y - 1.0, yp / betas)


def test_hotp_and_cubic_closed_form_vs_ode_on_grid():
    rng = np.random.default_rng(20240601)
    # 15 x 14 = 210 HOTP pairs, ε6 ∈ [-10, 10], t_f ∈ [0.3, 5] s (grid incl. ends + jitter)
    e6 = np.linspace(-10, 10, 15)
    tf = np.concatenate([[0.3, 5.0], rng.uniform(0.3, 5.0, 12)])
    E, T = (a.ravel() for a in np.meshgrid(e6, tf))
    ref = _ode_reference(hotp_coefficients(E), W * T)
    got = hotp_residual(E, T, W)
    assert E.size >= 200
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9)
    # cubic, 60 durations
    tf_c = np.linspace(0.3, 5.0, 60)
    ref_c = _ode_reference(np.tile(CUBIC_COEFFICIENTS, (tf_c.size, 1)), W * tf_c)
    np.testing.assert_allclose(cubic_residual(tf_c, W), ref_c, rtol=0, atol=1e-9)


# ----------------------------------------------------------------- exact references
def _mp_transform(coeffs, beta):
    """∫₀¹ q(τ) e^{−iβτ} dτ with mpmath at 30 digits (independent of the by-parts sum)."""
    with mpmath.workdps(30):
        q = [mpmath.mpf(float(c)) for c in coeffs]
        b = mpmath.mpf(float(beta))

        def f(t):
            acc = mpmath.mpf(0)
            for c in reversed(q):  # Horner, ascending coefficients (no mpmath.polyval:
                acc = acc * t + c  # its coefficient order changed between releases)
            return acc * mpmath.expj(-b * t)

        v = mpmath.quad(f, mpmath.linspace(0, 1, 9))
        return complex(v)


@pytest.mark.parametrize("beta", [0.0, 1e-9, 0.3, 1.999999, 2.0, 2.000001, 7.3, 40.0, -3.1,
                                  250.0])
def test_poly_exp_integral_vs_mpmath(beta):
    rng = np.random.default_rng(int(abs(beta) * 1000) % 2**31)
    q = rng.normal(size=7) * 5
    got = complex(poly_exp_integral(q, beta))
    ref = _mp_transform(q, beta)
    assert abs(got - ref) <= 1e-13 * max(1.0, np.abs(q).sum())


def test_hotp_matches_spherical_bessel_closed_form():
    # A² = (15 j2(k)/k²)² + ε6² (1.5 j3(k)/k²)², k = ω t_f/2 (derived in vibration.py)
    e6 = np.linspace(-10, 10, 21)[:, None]
    tf = np.linspace(0.05, 8.0, 400)[None, :]
    k = W * tf / 2
    ref = np.hypot(15 * spherical_jn(2, k) / k**2, e6 * 1.5 * spherical_jn(3, k) / k**2)
    np.testing.assert_allclose(hotp_residual(e6, tf, W), ref, rtol=0, atol=1e-12)
    # cubic: 3|j1(k)|/k
    np.testing.assert_allclose(cubic_residual(tf[0], W), 3 * np.abs(spherical_jn(1, k[0])) / k[0],
                               rtol=0, atol=1e-13)


def test_eps6_never_beats_the_quintic():
    # orthogonality of the even/odd parts: A(ε6, t_f) >= A(0, t_f) for every t_f
    e6 = np.linspace(-10, 10, 41)[:, None]
    tf = np.linspace(0.1, 5.0, 500)[None, :]
    assert np.all(hotp_residual(e6, tf, W) >= hotp_residual(0.0, tf, W) - 1e-15)


def test_quintic_zero_times_are_zeros_of_j2():
    z = quintic_zero_times(W, 5.0)
    # independent: zeros of spherical j2 (McMahon-bracketed Brent refinement via scipy)
    from scipy.optimize import brentq

    ref = np.array([brentq(lambda x: spherical_jn(2, x), a, b) for a, b in
                    [(5.0, 6.5), (8.5, 9.5)]]) * 2 / W
    np.testing.assert_allclose(z, ref, rtol=0, atol=1e-12)
    np.testing.assert_array_less(hotp_residual(0.0, z, W), 1e-14)
    # exactly two in (0, 5] for the paper's plant; the next one is beyond 5 s
    assert z.size == 2 and 2 * 12.3229 / W > 5.0


def test_small_beta_limit_is_one():
    # t_f -> 0: the link does not move, the motor jumps: A -> 1
    np.testing.assert_allclose(hotp_residual([0.0, 1.0, -7.0], 1e-9, W), 1.0, rtol=0, atol=1e-12)


# ----------------------------------------------------------------- trajectory-level API
class _Wrapped(Trajectory):
    """A trajectory without ``_residual_transform`` (forces the quadrature fallback)."""

    def __init__(self, inner, breakpoints=()):
        self.inner = inner
        self.breakpoints = tuple(breakpoints)

    t_f = property(lambda self: self.inner.t_f)
    start = property(lambda self: self.inner.start)
    end = property(lambda self: self.inner.end)

    def _evaluate_impl(self, t, order):
        return self.inner.evaluate(t, order)


class _TwoCubics(Trajectory):
    """Half a cubic move, then the other half delayed by ``d`` (piecewise r'; closed form)."""

    def __init__(self, t1, d, move):
        self.t1, self.d, self.move = t1, d, move
        self.c = Cubic(t1, 0.0, move / 2)
        self.breakpoints = (t1, d) if d != t1 else (t1,)

    t_f = property(lambda self: self.t1 + self.d)
    start = property(lambda self: 0.0)
    end = property(lambda self: self.move)

    def _evaluate_impl(self, t, order):
        return self.c.evaluate(t, order) + self.c.evaluate(t - self.d, order)


def test_quadrature_fallback_matches_closed_form():
    for traj in [HOTP(0.7, 2.2, 0.1, 0.9), Cubic(1.3, 0.0, -0.4), quintic(4.0, 0.0, 2.0)]:
        f_closed = residual_transform_of(traj, W)
        f_quad = residual_transform_of(_Wrapped(traj), W)
        assert abs(f_closed - f_quad) < 1e-11
        r = residual_vibration(_Wrapped(traj), P)
        assert r.method == "quadrature"
        assert abs(r.normalized - abs(f_closed)) < 1e-11


def test_quadrature_with_breakpoints_for_piecewise_reference():
    t1, d, move = 1.1, 0.6, 0.5
    traj = _TwoCubics(t1, d, move)
    fc = complex(residual_transform(CUBIC_COEFFICIENTS, W * t1))
    ref = 0.5 * fc * (1 + np.exp(-1j * W * d))  # superposition + time shift
    assert abs(residual_transform_of(traj, W) - ref) < 1e-11
    sim = simulate_residual(traj, P)
    assert abs(sim.normalized - abs(ref)) < 1e-9


def test_polynomial_residual_transform_protocol():
    traj = HOTP(0.3, 2.0, 1.0, -0.5)
    f = traj._residual_transform(W)
    np.testing.assert_allclose(f, _mp_transform(Polynomial(traj.coefficients).deriv().coef,
                                                W * 2.0), rtol=0, atol=1e-13)


def test_residual_vibration_result_units_and_dict():
    traj = HOTP(0.0039761, 2.928, math.radians(5), math.radians(45))
    r = residual_vibration(traj, P)
    assert r.method == "closed_form"
    np.testing.assert_allclose(r.normalized, hotp_residual(0.0039761, 2.928, W), rtol=0,
                               atol=1e-15)
    np.testing.assert_allclose(r.rad, math.radians(40) * r.normalized, rtol=1e-14, atol=0)
    np.testing.assert_allclose(r.deg, 40 * r.normalized, rtol=1e-14, atol=0)
    assert residual_vibration(traj, W) == r  # omega instead of params
    d = r.to_dict()
    assert {"residual_amplitude_normalized", "residual_amplitude_rad",
            "residual_amplitude_deg"} <= set(d)
    # a downward move has the same amplitude
    down = residual_vibration(HOTP(0.0039761, 2.928, math.radians(45), math.radians(5)), P)
    assert abs(down.rad - r.rad) < 1e-15


def test_residual_response_vs_ode_after_tf():
    traj = HOTP(0.4, 2.1, 0.2, 0.9)
    t_end = traj.t_f + 6.0

    def rhs(t, y):
        return [y[1], W**2 * (float(traj(t)) - y[0])]

    sol = solve_ivp(rhs, (0.0, traj.t_f), [traj.start, 0.0], method="DOP853", rtol=1e-13,
                    atol=1e-15)
    sol2 = solve_ivp(rhs, (traj.t_f, t_end), sol.y[:, -1], method="DOP853", rtol=1e-13,
                     atol=1e-15, dense_output=True)
    t = np.linspace(traj.t_f, t_end, 50)
    np.testing.assert_allclose(residual_response(traj, P, t), sol2.sol(t)[0] - traj.end,
                               rtol=0, atol=1e-10)
    amp = residual_vibration(traj, P).rad
    assert np.max(np.abs(residual_response(traj, P, t))) <= amp * (1 + 1e-12)
    with pytest.raises(InvalidParameterError, match="t must be >= t_f"):
        residual_response(traj, P, [traj.t_f - 0.1])


# ----------------------------------------------------------------- simulate_residual
@pytest.mark.parametrize("traj", [HOTP(0.0039761, 2.928, 0.0, math.radians(10)),
                                  HOTP(-6.0, 0.9, math.radians(10), math.radians(45)),
                                  Cubic(3.0, 0.0, math.radians(10))])
def test_simulate_residual_eq17_matches_closed_form(traj):
    sim = simulate_residual(traj, P)
    assert sim.method == "simulation"
    assert abs(sim.normalized - residual_vibration(traj, P).normalized) <= 1e-9


def test_simulate_residual_full_nonlinear_plant_with_gravity():
    # big move through large sin η; Mgl increased so the gravity term is large
    p = P.replace(Mgl=60.0)
    traj = HOTP(0.8, 2.5, math.radians(10), math.radians(120))
    sim = simulate_residual(traj, p, gravity=True)
    assert sim.method == "simulation_gravity"
    assert abs(sim.normalized - residual_vibration(traj, p).normalized) <= 1e-9
    # negative control: an uncompensated motor (ϑ = ϑ̃) leaves a large static + dynamic error
    from flexjoint.models.plant import link_acceleration

    def rhs(t, y):
        return [y[1], link_acceleration(y[0], float(traj(t)), p.K, p.J_l, p.Mgl)]

    s = solve_ivp(rhs, (0, traj.t_f), [traj.start, 0.0], rtol=1e-10, atol=1e-12)
    bad = math.hypot(s.y[0, -1] - traj.end, s.y[1, -1] / p.omega) / abs(traj.end - traj.start)
    assert abs(bad - sim.normalized) > 0.1


def test_simulate_residual_validates():
    traj = HOTP(0.0, 1.0)
    with pytest.raises(InvalidTypeError, match="JointParams"):
        simulate_residual(traj, 3.87)
    with pytest.raises(InvalidParameterError, match="rtol"):
        simulate_residual(traj, P, rtol=0.0)
    with pytest.raises(InvalidTypeError, match="gravity"):
        simulate_residual(traj, P, gravity="yes")


@pytest.mark.parametrize("call", [
    lambda: residual_vibration(HOTP(0.0, 1.0, 0.3, 0.3), P),
    lambda: residual_vibration(HOTP(0.0, 1.0), -1.0),
    lambda: residual_vibration(HOTP(0.0, 1.0), float("nan")),
    lambda: residual_transform_of(HOTP(0.0, 1.0), 0.0),
])
def test_bad_input_raises_value_error(call):
    with pytest.raises(InvalidParameterError):
        call()


def test_non_trajectory_rejected():
    with pytest.raises(InvalidTypeError, match="Trajectory"):
        residual_vibration(object(), P)


def test_quadrature_warns_when_inaccurate():
    class Rough(_Wrapped):
        def _evaluate_impl(self, t, order):
            out = self.inner.evaluate(t, order)
            if order >= 1:  # a discontinuous, highly oscillatory rate (no breakpoints given)
                out = out.copy()
                out[1] = out[1] + 1e-3 * np.sign(np.sin(2e4 * t))
            return out

    with pytest.warns(DoubtfulSettingWarning, match="quadrature"):
        residual_transform_of(Rough(HOTP(0.0, 1.0)), W)


# ----------------------------------------------------------------- literal eq. 45 (errata)
def test_eq45_literal_is_vectorised_and_not_the_residual():
    tf = np.array([0.56, 1.87, 2.928, 3.67])
    e6 = np.array([1.0, 0.05, 0.0039761, 0.01])
    lit = eq45_literal(e6, tf, W)
    assert lit.shape == (4,) and np.all(np.isfinite(lit))
    # it never matches the verified residual at Table 2's points
    assert np.all(np.abs(lit - hotp_residual(e6, tf, W)) > 0.1)
    # and it does not tend to the correct long-t_f limit 0: the doubled ε-sum gives 2(1−ε6)
    np.testing.assert_allclose(eq45_literal(0.0, 1e4, W), 2.0 / W, rtol=1e-3)


def test_poly_exp_basis_matches_generic_integral():
    from flexjoint._polyexp import PolyExpBasis

    rng = np.random.default_rng(11)
    q = rng.normal(size=(3, 6))
    beta = np.concatenate([rng.uniform(-3, 3, 40), [0.0, 2.0, -2.0, 1.9999999], rng.uniform(
        2, 300, 40)]).reshape(4, 21)
    got = PolyExpBasis(q)(beta)
    assert got.shape == (4, 21, 3)
    ref = np.stack([poly_exp_integral(q[r], beta) for r in range(3)], axis=-1)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-13)
    for sub in (beta[np.abs(beta) < 2], beta[np.abs(beta) >= 2]):  # single-regime paths
        np.testing.assert_allclose(PolyExpBasis(q)(sub), np.stack(
            [poly_exp_integral(q[r], sub) for r in range(3)], axis=-1), rtol=0, atol=1e-13)


@pytest.mark.parametrize("call, exc, match", [
    (lambda: hotp_residual(0.1, 0.0, W), InvalidParameterError, "t_f must be > 0"),
    (lambda: hotp_residual(0.1, [1.0, -2.0], W), InvalidParameterError, "t_f must be > 0"),
    (lambda: hotp_residual(float("nan"), 1.0, W), InvalidParameterError, "eps6 must be finite"),
    (lambda: hotp_residual(0.1, 1.0, float("inf")), InvalidParameterError, "omega"),
    (lambda: hotp_residual(0.1, 1e200, 1e200), InvalidParameterError, "overflows"),
    (lambda: cubic_residual([], W), InvalidParameterError, "empty"),
    (lambda: cubic_residual(True, W), InvalidTypeError, "t_f"),
    (lambda: cubic_residual(1.0, -W), InvalidParameterError, "omega must be > 0"),
    (lambda: __import__("flexjoint").residual_amplitude_coefficients([0, float("nan"), 1], W,
                                                                     1.0),
     InvalidParameterError, "coefficients"),
])
def test_vectorised_functions_validate(call, exc, match):
    with np.errstate(all="raise"), pytest.raises(exc, match=match):
        call()


def test_poly_exp_basis_takes_a_complex_beta():
    """β = −iλh of a damped exponential (the modal estimate in the motor PD loop): both
    representations (series for |β| < 2, by parts above) against scipy quad, 1e-13."""
    from scipy.integrate import quad

    from flexjoint._polyexp import PolyExpBasis

    coef = np.array([[1.0, -2.0, 0.5, 3.0], [0.0, 0.0, 1.0, 0.0]])
    basis = PolyExpBasis(coef)
    betas = np.array([0.3 + 0.2j, 1.9 - 0.1j, 2.5 + 1.0j, 40.0 + 11.0j, 5.0 + 30.0j, 0.5j])
    got = basis(betas)
    for i, b in enumerate(betas):
        for r, c in enumerate(coef):
            def f(t, c=c, b=b):
                return np.polyval(c[::-1], t) * np.exp(-1j * b * t)

            ref = (quad(lambda t: f(t).real, 0, 1, epsabs=1e-15, epsrel=1e-13, limit=200)[0]
                   + 1j * quad(lambda t: f(t).imag, 0, 1, epsabs=1e-15, epsrel=1e-13,
                               limit=200)[0])
            assert abs(got[i, r] - ref) <= 1e-13 * abs(ref)
    # a real β is unchanged by the complex path
    np.testing.assert_allclose(basis(np.array([0.7, 3.0]) + 0j), basis(np.array([0.7, 3.0])),
                               rtol=1e-15, atol=0)
