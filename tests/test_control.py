"""Controllers: one shared suite over both controllers, plus the fixed-time specifics.

References are independent of the code under test: closed forms (Lemma 6 settling time),
scipy solve_ivp at tight tolerance, finite differences, and the paper's printed formulae.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flexjoint import (
    HOTP,
    DoubtfulSettingWarning,
    FiniteTimeNTSMC,
    FixedTimeNTSMC,
    InvalidParameterError,
    JointParams,
    UnknownOptionError,
    simulate,
)
from flexjoint.control import Controller, fe1_coefficients
from flexjoint.errors import InvalidTypeError
from flexjoint.testing import continuous

# These tests check the continuous-time loop and its integrators: the controllers are the
# continuous idealisation (sample_time=0). The sampled default (2 kHz, zero-order hold) is
# tested in tests/test_simulate_sampling.py.
FixedTimeNTSMC = continuous(FixedTimeNTSMC)
FiniteTimeNTSMC = continuous(FiniteTimeNTSMC)


P = JointParams.paper()
REF15 = HOTP(4.2146e-3, 2.928, math.radians(15.0), math.radians(45.0))


def _fixed(**kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        return FixedTimeNTSMC(**kw)


CONTROLLERS = {
    "fixed-time": lambda: _fixed(T_s=1.0),
    "finite-time": lambda: FiniteTimeNTSMC(),
}


def _reaching_law(ctrl):
    """Designed closed-loop ṡ(s) of each controller (eq. 54 / eq. 59 with d = 0)."""
    if isinstance(ctrl, FixedTimeNTSMC.cls):
        k, a = math.pi / (2 * ctrl.T_s * ctrl.alpha_s), ctrl.alpha_s
        return lambda s: -k * np.sign(s) * (abs(s) ** (1 + a) + abs(s) ** (1 - a))
    return lambda s: -ctrl.kappa1 * np.tanh(0.5 * ctrl.omega * s) - ctrl.kappa2 * s


# ---------------------------------------------------------------------------------------------
# shared suite
# ---------------------------------------------------------------------------------------------
@pytest.fixture(params=sorted(CONTROLLERS))
def ctrl(request):
    return CONTROLLERS[request.param]()


def test_is_controller_with_declared_states(ctrl):
    assert isinstance(ctrl, Controller)
    out = ctrl.evaluate_state(0.0, np.zeros(4), np.array([0.1, 0.0, 0.0]), model=P)
    assert out.z_dot.shape == (ctrl.n_states,)
    assert np.shape(out.u) == ()


def test_batched_evaluation_equals_elementwise(ctrl):
    rng = np.random.default_rng(3)
    x = rng.normal(scale=0.5, size=(7, 4))
    ref = rng.normal(scale=0.5, size=(3, 7))
    z = rng.normal(scale=0.2, size=(7, ctrl.n_states))
    out = ctrl.evaluate_state(0.0, x, ref, z, model=P)
    for i in range(7):
        one = ctrl.evaluate_state(0.0, x[i], ref[:, i], z[i], model=P)
        np.testing.assert_allclose(out.u[i], one.u, rtol=0, atol=1e-12)
        np.testing.assert_allclose(out.s[i], one.s, rtol=0, atol=1e-12)


def test_control_cancels_phi_and_gives_designed_reaching_law(ctrl):
    """With d = 0, ṡ computed by finite differences along the error dynamics (5) equals the
    designed reaching law: ė1 = e2, ė2 = u + φ, ż = z_dot."""
    rng = np.random.default_rng(7)
    law = _reaching_law(ctrl)
    for _ in range(20):
        x = rng.normal(scale=0.4, size=4)
        ref = rng.normal(scale=0.4, size=3)
        z = rng.normal(scale=0.3, size=ctrl.n_states)
        out = ctrl.evaluate_state(0.0, x, ref, z, model=P)
        e2 = ref[1] - x[3]
        phi = P.K / P.J_m * (x[2] - x[0]) + ref[2]
        e2dot = out.u + phi
        h = 1e-6
        # move the error state along its derivative and re-evaluate s (ref acceleration
        # enters only via φ, which is already accounted for)
        xs = x.copy()
        xs[2] -= h * e2          # e1 -> e1 + h e2
        xs[3] -= h * e2dot       # e2 -> e2 + h ė2
        zs = z + h * out.z_dot
        s_plus = ctrl.evaluate_state(0.0, xs, ref, zs, model=P).s
        xm = x.copy()
        xm[2] += h * e2
        xm[3] += h * e2dot
        zm = z - h * out.z_dot
        s_minus = ctrl.evaluate_state(0.0, xm, ref, zm, model=P).s
        sdot = (s_plus - s_minus) / (2 * h)
        np.testing.assert_allclose(sdot, law(float(out.s)), rtol=1e-5, atol=1e-6)


def test_closed_loop_s_follows_reaching_law_and_stays_at_zero(ctrl):
    """s(t) of the full simulation vs an independent solve of the scalar reaching law."""
    res = simulate(P, ctrl, REF15, t_span=(0.0, 1.5), dt=1e-4, save_every=10)
    law = _reaching_law(ctrl)
    s0 = float(res.s[0])
    ref = solve_ivp(lambda t, s: [law(s[0])], (0.0, 1.5), [s0], t_eval=res.t,
                    rtol=1e-11, atol=1e-13, method="LSODA")
    assert ref.success
    np.testing.assert_allclose(res.s, ref.y[0], rtol=0, atol=1e-6 + 1e-6 * abs(s0))
    # once |s| is tiny it stays tiny (fixed-time: reached at ~0.2 s; finite-time: s(0) = 0)
    k = int(np.argmax(np.abs(res.s) < 1e-6))
    assert np.abs(res.s[k]) < 1e-6 and res.t[k] < 0.6
    assert np.max(np.abs(res.s[k:])) < 1e-5


@pytest.mark.slow
def test_s_returns_to_zero_after_it_is_reached(ctrl):
    """Fixed-time: s reaches 0 in finite time; finite-time: s(0) = 0 and it stays there."""
    res = simulate(P, ctrl, REF15, t_span=(0.0, 3.0), dt=1e-4, save_every=20, solver="rk4")
    tail = res.t >= 1.2
    assert np.max(np.abs(res.s[tail])) < 1e-8


def test_gains_roundtrip(ctrl):
    d = ctrl.to_dict()
    assert d["type"] == ctrl.name
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        again = type(ctrl).from_dict(d)
    assert again == ctrl
    with pytest.raises(UnknownOptionError, match="bogus"):
        type(ctrl).from_dict({**ctrl.gains(), "bogus": 1.0})


def test_evaluate_validates_inputs(ctrl):
    with pytest.raises(InvalidParameterError, match="model must be a JointParams"):
        ctrl.evaluate_state(0.0, np.zeros(4), np.zeros(3), model=None)
    with pytest.raises(InvalidParameterError, match="ref must have shape"):
        ctrl.evaluate_state(0.0, np.zeros(4), np.zeros(2), model=P)
    with pytest.raises(InvalidParameterError, match="trailing axis of length 4"):
        ctrl.evaluate_state(0.0, np.zeros(3), np.zeros(3), model=P)
    with pytest.raises(InvalidParameterError, match="finite"):
        ctrl.evaluate_state(0.0, np.array([np.nan, 0, 0, 0]), np.zeros(3), model=P)
    with pytest.raises(InvalidParameterError, match="z must have shape"):
        ctrl.evaluate_state(0.0, np.zeros(4), np.zeros(3), np.zeros(5), model=P)


# ---------------------------------------------------------------------------------------------
# gain validation
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("kw", "match"), [
    ({"T_s": 0.3, "T_e": 0.3}, r"T_s must be > T_e"),
    ({"T_s": 0.2}, r"T_s must be > T_e"),
    ({"T_e": 0.0}, r"T_e must be > 0"),
    ({"T_e": -1.0}, r"T_e must be > 0"),
    ({"alpha": 1.0}, r"alpha must lie in \(0.0, 1.0\)"),
    ({"alpha": 0.0}, r"alpha must lie in"),
    ({"alpha_s": 1.5}, r"alpha_s must lie in"),
    ({"xi": 0.0}, r"xi must be > 0"),
    ({"fe1": "printed"}, r"fe1 must be one of 'c1', 'literal'"),
    ({"T_s": float("nan")}, r"T_s must be finite"),
])
def test_fixed_time_rejects_bad_gains(kw, match):
    with pytest.raises(InvalidParameterError, match=match):
        _fixed(**kw)


def test_fixed_time_rejects_settings_that_break_eq50():
    # 1 - α - ξ ln ξ <= 0: eq. 50 divides by it
    with pytest.raises(InvalidParameterError, match=r"1 - alpha - xi\*ln\(xi\) = .* <= 0"):
        _fixed(alpha=0.5, xi=3.0)
    # printed coefficients with α = 0.02, ξ = 1.591: f + sig^{1+α} changes sign inside ξ, an
    # equilibrium of the sliding dynamics away from 0 (independent check of that claim below)
    alpha, xi = 0.02, 1.591
    D = 1 - alpha - xi * math.log(xi)
    a, b = (-1 - math.log(xi)) / D, xi ** (-2 * alpha) / D
    e = np.linspace(1e-3, xi, 5000)
    assert np.min(a * e ** (2 - alpha) + b * e * xi**e + e ** (1 + alpha)) < 0
    with pytest.raises(InvalidParameterError, match="spurious equilibrium"):
        _fixed(alpha=alpha, xi=xi, fe1="literal")
    _fixed(alpha=alpha, xi=xi, fe1="c1")      # the C¹ form is fine there


def test_fixed_time_rejects_non_numbers():
    with pytest.raises(InvalidTypeError, match="T_s must be a real number"):
        _fixed(T_s="1")


@pytest.mark.parametrize(("kw", "match"), [
    ({"q1": 0.0}, "q1 must be > 0"),
    ({"q2": -90.0}, "q2 must be > 0"),
    ({"alpha1": 1.0}, "alpha1 must lie in"),
    ({"alpha2": 0.0}, "alpha2 must lie in"),
    ({"kappa1": -3.0}, "kappa1 must be > 0"),
    ({"kappa2": 0.0}, "kappa2 must be > 0"),
    ({"omega": 0.0}, "omega must be > 0"),
])
def test_finite_time_rejects_bad_gains(kw, match):
    with pytest.raises(InvalidParameterError, match=match):
        FiniteTimeNTSMC(**kw)


def test_paper_xi_warns_but_small_xi_does_not():
    with pytest.warns(DoubtfulSettingWarning, match=r"outside \(0, 1/e\)"):
        FixedTimeNTSMC(xi=0.55)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        FixedTimeNTSMC(xi=0.3)


# ---------------------------------------------------------------------------------------------
# eq. 50/51: the nonsingular function
# ---------------------------------------------------------------------------------------------
def _printed_coefficients(alpha, xi):
    """Eq. 50 as printed (independent re-typing of the paper's formula)."""
    D = 1 - alpha - xi * math.log(xi)
    return (-1 - math.log(xi)) / D, xi ** (-2 * alpha) / D


def test_literal_coefficients_are_the_printed_ones():
    a, b = fe1_coefficients(0.6, 0.55, "literal")
    ap, bp = _printed_coefficients(0.6, 0.55)
    assert a == pytest.approx(ap, abs=1e-15) and b == pytest.approx(bp, abs=1e-15)


@pytest.mark.parametrize(("alpha", "xi"), [(0.6, 0.55), (0.6, 0.3), (0.3, 0.2), (0.5, 1.2)])
def test_c1_form_is_continuous_and_c1_at_xi(alpha, xi):
    c = _fixed(alpha=alpha, xi=xi)
    h = 1e-9
    for side in (1.0, -1.0):
        e = side * xi
        lo, hi = c.fe1_value(e - side * h), c.fe1_value(e + side * h)
        assert abs(float(hi - lo)) < 1e-7
        dlo, dhi = c.fe1_derivative(e - side * h), c.fe1_derivative(e + side * h)
        assert abs(float(dhi - dlo)) < 1e-6
    # outside branch is exactly sig(e1)^{1-α}: match its value and slope at ξ
    assert float(c.fe1_value(xi)) == pytest.approx(xi ** (1 - alpha), abs=1e-12)
    assert float(c.fe1_derivative(xi)) == pytest.approx((1 - alpha) * xi ** (-alpha), abs=1e-12)


def test_c1_equals_literal_when_xi_equals_alpha():
    for a in (0.2, 0.35):
        np.testing.assert_allclose(fe1_coefficients(a, a, "c1"), fe1_coefficients(a, a, "literal"),
                                   rtol=0, atol=1e-12)


def test_literal_form_jumps_at_xi_for_paper_values():
    """Eq. 50 as printed with α = 0.6, ξ = 0.55: value and slope jump at |e1| = ξ."""
    alpha, xi = 0.6, 0.55
    c = _fixed(alpha=alpha, xi=xi, fe1="literal")
    a, b = _printed_coefficients(alpha, xi)
    inside = a * xi ** (2 - alpha) + b * xi * xi**xi
    outside = xi ** (1 - alpha)
    assert float(c.fe1_value(xi)) == pytest.approx(inside, abs=1e-12)
    assert float(c.fe1_value(xi + 1e-12)) == pytest.approx(outside, abs=1e-9)
    assert inside - outside > 0.08          # 0.8741 vs 0.7873
    slope_in = a * (2 - alpha) * xi ** (1 - alpha) + b * xi**xi * (1 + xi * math.log(xi))
    slope_out = (1 - alpha) * xi ** (-alpha)
    assert float(c.fe1_derivative(xi)) == pytest.approx(slope_in, abs=1e-12)
    assert slope_in - slope_out > 0.15      # 0.7501 vs 0.5726


@pytest.mark.parametrize("form", ["c1", "literal"])
def test_fe1_derivative_matches_finite_differences(form):
    c = _fixed(fe1=form)
    # skip |e1| = ξ (literal form jumps) and e1 = 0 (f' is only Hölder-0.4 there, so the
    # central difference itself is off by ~h^0.4; the value f'(0) = b is checked below)
    e = np.linspace(-1.5, 1.5, 301)
    e = e[(np.abs(np.abs(e) - c.xi) > 1e-3) & (np.abs(e) > 1e-3)]
    h = 1e-6
    fd = (c.fe1_value(e + h) - c.fe1_value(e - h)) / (2 * h)
    np.testing.assert_allclose(c.fe1_derivative(e), fd, rtol=0, atol=1e-6)
    # f is odd, f'(0) = b (eq. 51 at e1 = 0) and f' > 0 on the paper's values
    np.testing.assert_allclose(c.fe1_value(-e), -c.fe1_value(e), rtol=0, atol=1e-15)
    assert float(c.fe1_derivative(0.0)) == pytest.approx(c.fe1_coefficients[1], abs=1e-12)
    grid = np.linspace(0, 3, 3001)
    assert np.all(c.fe1_derivative(grid) > 0)


def test_fe1_needs_no_warning_at_zero_error():
    c = _fixed()
    with np.errstate(all="raise"):
        assert float(c.fe1_value(0.0)) == 0.0
        assert np.isfinite(c.fe1_derivative(np.array([0.0, 1.0, -2.0]))).all()
        out = c.evaluate_state(0.0, np.zeros(4), np.zeros(3), model=P)
    assert float(out.u) == 0.0 and float(out.s) == 0.0


# ---------------------------------------------------------------------------------------------
# Lemma 6 (eq. 8-10) and the sliding-surface phase
# ---------------------------------------------------------------------------------------------
def _lemma6_rhs(T, mu, kind):
    k = math.pi / (2 * T * mu)
    if kind == "signed":
        return lambda t, L: [-k * np.sign(L[0]) * (abs(L[0]) ** (1 - mu) + abs(L[0]) ** (1 + mu))]
    sigm = lambda v: 1.0 / (1.0 + math.exp(v))  # noqa: E731 - the paper's printed "Sig"
    return lambda t, L: [-k * (sigm(L[0]) ** (1 - mu) + sigm(L[0]) ** (1 + mu))]


@pytest.mark.slow
@pytest.mark.parametrize("L0", [0.01, 0.5, 3.0, 100.0, -20.0])
@pytest.mark.parametrize(("T", "mu"), [(1.0, 0.1), (0.7, 0.6)])
def test_lemma6_settling_time_closed_form(L0, T, mu):
    eps = 1e-6
    ev = lambda t, L: abs(L[0]) - eps  # noqa: E731
    ev.terminal = True
    sol = solve_ivp(_lemma6_rhs(T, mu, "signed"), (0, 2 * T), [L0], events=ev, rtol=1e-11,
                    atol=1e-14, method="LSODA")
    t_hit = sol.t_events[0][0]
    expected = 2 * T / math.pi * (math.atan(abs(L0) ** mu) - math.atan(eps**mu))
    assert t_hit == pytest.approx(expected, abs=1e-5)
    assert t_hit < 2 * T / math.pi * math.atan(abs(L0) ** mu) < T


def test_lemma6_fails_with_the_printed_sigmoid():
    """With Sig(x) = 1/(1+e^x) the right-hand side never vanishes: L runs away through 0."""
    sol = solve_ivp(_lemma6_rhs(1.0, 0.1, "sigmoid"), (0, 1.0), [0.5], rtol=1e-9, atol=1e-12)
    assert sol.y[0, -1] < -1.0


def test_on_surface_error_reaches_xi_within_Ts_minus_Te():
    """On s = 0 with |e1| > ξ: ė1 = -c(sig^{1-α} + sig^{1+α}) is Lemma 6 with T = T_s - T_e."""
    c = _fixed(T_s=1.0)
    for e0 in (0.6, 2.0, 50.0):
        ev = lambda t, e: abs(e[0]) - c.xi  # noqa: E731
        ev.terminal = True
        rhs = lambda t, e: [-c.c * (float(c.fe1_value(e[0])) + np.sign(e[0]) * abs(e[0]) ** 1.6)]  # noqa: E731
        sol = solve_ivp(rhs, (0, 5), [e0], events=ev, rtol=1e-11, atol=1e-13)
        T = c.T_s - c.T_e
        expected = 2 * T / math.pi * (math.atan(e0**c.alpha) - math.atan(c.xi**c.alpha))
        assert sol.t_events[0][0] == pytest.approx(expected, abs=1e-6)
        assert expected < T
