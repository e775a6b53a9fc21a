"""Trajectory models: eq. 22 boundary conditions, hold, derivatives, monotonicity, eq. 18."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.polynomial import Polynomial

from flexjoint import (
    HOTP,
    Cubic,
    InvalidParameterError,
    InvalidTypeError,
    JointParams,
    PolynomialTrajectory,
    gravity_compensated_motor_angle,
    hotp_monotonic_interval,
    quintic,
)
from flexjoint.models.plant import link_acceleration
from flexjoint.trajectories import hotp_coefficients

finite = dict(allow_nan=False, allow_infinity=False)
eps6_st = st.floats(-50.0, 50.0, **finite)
tf_st = st.floats(0.05, 20.0, **finite)
angle_st = st.floats(-3.0, 3.0, **finite)


def _scale(*vals):
    return max(1.0, *(abs(v) for v in vals))


# ----------------------------------------------------------------- eq. 22 boundary values
@pytest.mark.slow
@settings(max_examples=150, deadline=None)
@given(eps6=eps6_st, t_f=tf_st, eta0=angle_st, etaf=angle_st)
def test_hotp_boundary_conditions_eq22(eps6, t_f, eta0, etaf):
    traj = HOTP(eps6, t_f, eta0, etaf)
    d = traj.evaluate(np.array([0.0, t_f]), order=2)
    tol = 1e-12 * _scale(eps6) * _scale(eta0, etaf)
    np.testing.assert_allclose(d[0], [eta0, etaf], rtol=0, atol=tol)
    np.testing.assert_allclose(d[1] * t_f, [0.0, 0.0], rtol=0, atol=tol * 10)
    np.testing.assert_allclose(d[2] * t_f**2, [0.0, 0.0], rtol=0, atol=tol * 100)


def test_eq47_coefficients_solve_eq23_for_any_eps6():
    # independent: solve the constraint system (eq. 46 corrected) for ε3, ε4, ε5
    a = np.array([[1.0, 1.0, 1.0], [5.0, 4.0, 3.0], [20.0, 12.0, 6.0]])
    for e6 in np.linspace(-10, 10, 41):
        e5, e4, e3 = np.linalg.solve(a, [1.0 - e6, -6.0 * e6, -30.0 * e6])
        np.testing.assert_allclose(hotp_coefficients(e6), [0, 0, 0, e3, e4, e5, e6],
                                   rtol=0, atol=1e-12)


def test_eq56_is_eq47_with_eps6_one():
    np.testing.assert_array_equal(hotp_coefficients(1.0), [0, 0, 0, 9.0, -12.0, 3.0, 1.0])


def test_quintic_is_hotp_eps6_zero_and_satisfies_eq22():
    q = quintic(2.5, 0.1, 0.9)
    np.testing.assert_array_equal(q.coefficients, [0, 0, 0, 10, -15, 6, 0])
    d = q.evaluate(np.array([0.0, 2.5]), order=2)
    np.testing.assert_allclose(d, [[0.1, 0.9], [0, 0], [0, 0]], rtol=0, atol=1e-14)


def test_cubic_is_c1_only_acceleration_jumps():
    t_f, e0, ef = 3.0, 0.0, math.radians(10)
    c = Cubic(t_f, e0, ef)
    d = c.evaluate(np.array([0.0, t_f]), order=2)
    np.testing.assert_allclose(d[:2], [[e0, ef], [0, 0]], rtol=0, atol=1e-15)
    # p'' = 6 − 12τ: ±6Δ/t_f² at the ends (inside), 0 outside -> jump
    np.testing.assert_allclose(d[2], [6 * (ef - e0) / t_f**2, -6 * (ef - e0) / t_f**2],
                               rtol=1e-13, atol=0)
    outside = c.evaluate(np.array([-1e-9, t_f + 1e-9]), order=2)
    np.testing.assert_array_equal(outside[2], [0.0, 0.0])
    assert abs(d[2, 0] - outside[2, 0]) > 0.01


# ----------------------------------------------------------------- hold outside [0, t_f]
@pytest.mark.parametrize("traj", [HOTP(0.4, 2.0, 0.2, -0.7), Cubic(1.5, 1.0, 2.0),
                                  quintic(0.8, 0.0, 1.0)])
def test_hold_before_start_and_after_end(traj):
    t = np.array([-5.0, -1e-12, traj.t_f + 1e-12, traj.t_f + 7.0])
    d = traj.evaluate(t, order=4)
    np.testing.assert_array_equal(d[0], [traj.start, traj.start, traj.end, traj.end])
    np.testing.assert_array_equal(d[1:], 0.0)
    np.testing.assert_array_equal(traj(t), d[0])


# ----------------------------------------------------------------- derivatives
@settings(max_examples=60, deadline=None)
@given(eps6=eps6_st, t_f=st.floats(0.2, 10.0, **finite), eta0=angle_st, etaf=angle_st)
def test_derivatives_match_numpy_polynomial(eps6, t_f, eta0, etaf):
    traj = HOTP(eps6, t_f, eta0, etaf)
    t = np.linspace(0.0, t_f, 23)
    d = traj.evaluate(t, order=6)
    # independent reference: numpy Polynomial in t (not in τ), differentiated k times
    c = np.array([0, 0, 0, 10 - eps6, -15 + 3 * eps6, 6 - 3 * eps6, eps6], dtype=float)
    p_t = eta0 + (etaf - eta0) * Polynomial(c / t_f ** np.arange(7))
    for k in range(7):
        ref = p_t.deriv(k)(t) if k else p_t(t)
        scale = _scale(eps6) * _scale(eta0, etaf) * 100.0 / min(1.0, t_f) ** k
        np.testing.assert_allclose(d[k], ref, rtol=0, atol=1e-12 * scale)


@pytest.mark.parametrize("traj", [HOTP(1.0, 3.0, 0.1, 0.8), Cubic(2.0, 0.0, 1.0)])
def test_derivatives_match_central_differences(traj):
    t = np.linspace(0.1, traj.t_f - 0.1, 9)
    h = 1e-5
    up, dn = traj.evaluate(t + h, order=3), traj.evaluate(t - h, order=3)
    d = traj.evaluate(t, order=3)
    for k in range(3):
        fd = (up[k] - dn[k]) / (2 * h)  # O(h²) ≈ 1e-10 truncation, 1e-11 rounding
        np.testing.assert_allclose(fd, d[k + 1], rtol=0, atol=1e-7)


# ----------------------------------------------------------------- monotonicity
def test_monotonic_interval_is_minus10_plus10():
    assert hotp_monotonic_interval() == (-10.0, 10.0)


@settings(max_examples=100, deadline=None)
@given(eps6=eps6_st)
def test_velocity_factorisation_used_in_the_derivation(eps6):
    # p'(τ) = τ²(1−τ)²(30 − 3ε6(1 − 2τ)) : check against the coefficients of eq. 47
    tau = np.linspace(0, 1, 57)
    dp = Polynomial(hotp_coefficients(eps6)).deriv()(tau)
    ref = tau**2 * (1 - tau) ** 2 * (30 - 3 * eps6 * (1 - 2 * tau))
    np.testing.assert_allclose(dp, ref, rtol=0, atol=1e-13 * _scale(eps6))


def _min_velocity(eps6, n=200001):
    # dense grid, refined near both ends where the sign change appears first
    tau = np.concatenate([np.linspace(0, 1, n), np.geomspace(1e-9, 1e-2, 2001),
                          1 - np.geomspace(1e-9, 1e-2, 2001)])
    return HOTP(eps6, 1.0).evaluate(tau, order=1)[1].min()


@pytest.mark.parametrize("eps6", [-10.0, -9.999, -5.0, 0.0, 0.5, 1.0, 9.999, 10.0])
def test_monotonic_inside_closed_interval(eps6):
    assert _min_velocity(eps6) >= -1e-13  # rounding of polyval near τ = 1


@pytest.mark.parametrize("eps6", [-10.01, 10.01, -10.5, 10.5, -30.0, 30.0])
def test_not_monotonic_just_beyond_the_ends(eps6):
    assert _min_velocity(eps6) < -1e-10  # ≈ -1.1e-9 at |ε6| = 10.01
    # and p' has a real root strictly inside (0, 1)
    roots = Polynomial(hotp_coefficients(eps6)).deriv().roots()
    real = roots[np.abs(roots.imag) < 1e-9].real
    assert np.any((real > 1e-6) & (real < 1 - 1e-6))


def test_paper_interval_zero_one_is_strictly_inside():
    lo, hi = hotp_monotonic_interval()
    assert lo < 0.0 and hi > 1.0


# ----------------------------------------------------------------- eq. 18
def test_gravity_compensated_motor_angle_reduces_eq1_to_eq17():
    p = JointParams.paper()
    rng = np.random.default_rng(3)
    theta_tilde = rng.uniform(-2, 2, 50)
    eta = rng.uniform(-3, 3, 50)
    theta = gravity_compensated_motor_angle(theta_tilde, eta, p)
    np.testing.assert_allclose(theta, theta_tilde + p.Mgl / p.K * np.sin(eta), rtol=0,
                               atol=1e-15)
    # link equation of eq. 2 with this motor angle == eq. 17
    np.testing.assert_allclose(link_acceleration(eta, theta, p.K, p.J_l, p.Mgl),
                               p.omega**2 * (theta_tilde - eta), rtol=0, atol=1e-13)
    # without compensation it is not eq. 17 (the check above can fail)
    assert np.max(np.abs(link_acceleration(eta, theta_tilde, p.K, p.J_l, p.Mgl)
                         - p.omega**2 * (theta_tilde - eta))) > 0.1


def test_gravity_compensated_motor_angle_validates():
    with pytest.raises(InvalidTypeError, match="JointParams"):
        gravity_compensated_motor_angle(0.0, 0.0, None)
    with pytest.raises(InvalidParameterError, match="eta must be finite"):
        gravity_compensated_motor_angle(0.0, float("nan"), JointParams.paper())


# ----------------------------------------------------------------- validation
@pytest.mark.parametrize("kwargs, match", [
    (dict(eps6=float("nan"), t_f=1.0), "eps6 must be finite"),
    (dict(eps6=0.0, t_f=0.0), "t_f must be > 0"),
    (dict(eps6=0.0, t_f=-1.0), "t_f must be > 0"),
    (dict(eps6=0.0, t_f=float("inf")), "t_f must be finite"),
])
def test_hotp_rejects_bad_input(kwargs, match):
    with pytest.raises(InvalidParameterError, match=match):
        HOTP(**kwargs)


def test_polynomial_trajectory_rejects_non_normalised():
    with pytest.raises(InvalidParameterError, match="p\\(1\\)=1"):
        PolynomialTrajectory([0.0, 2.0], 1.0)


def test_evaluate_rejects_too_high_order_and_nan_time():
    traj = HOTP(0.0, 1.0)
    with pytest.raises(InvalidParameterError, match="order must be <="):
        traj.evaluate(0.5, order=traj.max_order + 1)
    with pytest.raises(InvalidParameterError, match="t must be finite"):
        traj.evaluate([0.1, float("nan")])
