"""Property-based fuzzing of the public API (hypothesis).

For every entry point two properties are checked:

* **valid** random inputs never give NaN/inf (and never emit a floating-point error:
  the numerics run under ``numpy.errstate(all="raise")``; underflow to zero is the
  correctly rounded result and is the only exception allowed);
* **invalid** random inputs (NaN, ±inf, out-of-range, wrong types, wrong shapes) always
  raise one of the documented :mod:`flexjoint.errors` exceptions (subclasses of
  ``ValueError``/``TypeError``) and nothing else (no ``RuntimeWarning``, no
  ``ZeroDivisionError``, no silent NaN).

Each entry point gets at least ``N_VALID + N_INVALID`` = 1,000 examples per run; the
``COUNTS`` tally (printed at the end of the module with ``pytest -s``) records how many
inputs each entry point actually took, and the last test asserts the 1,000 floor.
"""

from __future__ import annotations

import math
import warnings
from collections import Counter

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import flexjoint as fj
from flexjoint import (
    DoubtfulSettingWarning,
    FlexjointError,
    InvalidParameterError,
    InvalidTypeError,
    SimulationDivergedError,
    UnknownOptionError,
)
from flexjoint.config import parse_config

pytestmark = pytest.mark.slow  # slow tier (README, Run the tests)

N_VALID = 500
N_INVALID = 500
FLOOR = 1000
COUNTS: Counter[str] = Counter()

DOCUMENTED = (InvalidParameterError, InvalidTypeError, UnknownOptionError)
VALID = settings(max_examples=N_VALID, deadline=None,
                 suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
INVALID = settings(max_examples=N_INVALID, deadline=None,
                   suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


def numerics():
    """Raise on every floating-point problem except harmless underflow to zero."""
    return np.errstate(all="raise", under="ignore")


def assert_finite(*arrays):
    for a in arrays:
        a = np.asarray(a)
        assert np.all(np.isfinite(a)), f"non-finite output: {a!r}"


def assert_rejects(fn, *args, **kwargs):
    """``fn`` must raise a documented flexjoint error (ValueError/TypeError subclass)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a RuntimeWarning on the way to a raise is a bug
        with numerics():
            with pytest.raises(DOCUMENTED) as info:
                fn(*args, **kwargs)
    assert isinstance(info.value, FlexjointError)
    assert isinstance(info.value, (ValueError, TypeError))
    assert str(info.value), "error without a message"
    return info.value


# ---------------------------------------------------------------- strategies
def _not_a_number(text: str) -> bool:
    """Numeric strings such as '0' are coerced by numpy (check_array) and accepted."""
    try:
        float(text)
    except ValueError:
        return True
    return False


def reals(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


NON_FINITE = st.sampled_from([math.nan, math.inf, -math.inf, np.float64("nan")])
WRONG_TYPE = st.one_of(st.text(max_size=5), st.none(), st.booleans(),
                       st.lists(st.floats(), min_size=0, max_size=3),
                       st.complex_numbers(allow_nan=False, allow_infinity=False),
                       st.dictionaries(st.text(max_size=2), st.integers(), max_size=2))
#: anything that is not a finite real number
NOT_A_FINITE_REAL = st.one_of(NON_FINITE, WRONG_TYPE)


def non_positive():
    return st.one_of(st.just(0.0), st.just(-0.0), reals(-1e12, -1e-300), NOT_A_FINITE_REAL)


PLANT = st.fixed_dictionaries({
    "K": reals(1e-2, 1e4), "J_m": reals(1e-2, 1e3), "J_l": reals(1e-2, 1e3),
    "Mgl": reals(0.0, 1e3)})


# ---------------------------------------------------------------- JointParams
@VALID
@given(PLANT)
def test_joint_params_valid(kw):
    COUNTS["JointParams"] += 1
    with numerics():
        p = fj.JointParams(**kw)
        assert_finite(p.omega, *p.to_dict().values())
    assert p.omega > 0 and p.to_dict() == {k: float(v) for k, v in kw.items()}


@INVALID
@given(PLANT, st.sampled_from(["K", "J_m", "J_l", "Mgl"]), st.data())
def test_joint_params_invalid(kw, field, data):
    COUNTS["JointParams"] += 1
    bad = data.draw(non_positive() if field != "Mgl" else
                    st.one_of(reals(-1e12, -1e-300), NOT_A_FINITE_REAL))
    err = assert_rejects(fj.JointParams, **(kw | {field: bad}))
    assert field in str(err)


# ---------------------------------------------------------------- trajectories
TIMES = st.lists(reals(-1e3, 1e3), min_size=1, max_size=8)


@VALID
@given(reals(-10.0, 10.0), reals(1e-2, 1e2), reals(-10.0, 10.0), reals(-10.0, 10.0),
       st.lists(reals(-2.0, 2.0), min_size=1, max_size=8), st.integers(0, 6),
       st.sampled_from(["hotp", "cubic"]))
def test_trajectory_evaluate_valid(eps6, t_f, start, end, frac, order, kind):
    COUNTS["HOTP/Cubic.evaluate"] += 1
    traj = fj.HOTP(eps6, t_f, start, end) if kind == "hotp" else fj.Cubic(t_f, start, end)
    t = np.array(frac) * t_f
    order = min(order, traj.max_order)
    with numerics():
        y = traj.evaluate(t, order=order)
    assert y.shape == (order + 1, t.size)
    assert_finite(y)
    # held constant outside [0, t_f], continuous at the ends
    assert np.all(y[0][t < 0.0] == start) and np.all(y[0][t > t_f] == end)
    scale = max(1.0, abs(start), abs(end))
    assert np.all(np.abs(y[0][t == t_f] - end) <= 1e-12 * scale * (1 + abs(eps6)))
    assert np.all(np.abs(y[0][t == 0.0] - start) <= 1e-12 * scale)


@INVALID
@given(st.data())
def test_trajectory_invalid(data):
    COUNTS["HOTP/Cubic.evaluate"] += 1
    good = {"eps6": 0.1, "t_f": 3.0, "start": 0.0, "end": 1.0}
    case = data.draw(st.sampled_from(["eps6", "t_f", "start", "end", "t", "order",
                                      "cubic_t_f"]))
    if case in good:
        bad = data.draw(non_positive() if case == "t_f" else NOT_A_FINITE_REAL)
        assert_rejects(fj.HOTP, **(good | {case: bad}))
    elif case == "cubic_t_f":
        assert_rejects(fj.Cubic, data.draw(non_positive()))
    elif case == "t":
        t = data.draw(st.one_of(
            st.lists(reals(-10, 10), min_size=1, max_size=4).map(lambda v: v + [math.nan]),
            st.lists(reals(-10, 10), min_size=0, max_size=4).map(lambda v: v + [math.inf]),
            st.text(min_size=1, max_size=3).filter(_not_a_number), st.just([[1.0], [1.0, 2.0]])))
        assert_rejects(fj.HOTP(**good).evaluate, t)
    else:
        order = data.draw(st.one_of(st.integers(-100, -1), st.integers(9, 100),
                                    st.floats(0.1, 5.9).filter(lambda v: not v.is_integer()),
                                    st.text(max_size=2), st.none()))
        assert_rejects(fj.HOTP(**good).evaluate, [0.5], order=order)


# ---------------------------------------------------------------- residual functions
@VALID
@given(st.lists(st.tuples(reals(-10.0, 10.0), reals(1e-3, 50.0)), min_size=1, max_size=6),
       reals(1e-2, 50.0))
def test_residual_functions_valid(pairs, omega):
    COUNTS["hotp_residual/cubic_residual/residual_amplitude_coefficients"] += 1
    eps6 = np.array([p[0] for p in pairs])
    t_f = np.array([p[1] for p in pairs])
    with numerics():
        a = fj.hotp_residual(eps6, t_f, omega)
        c = fj.cubic_residual(t_f, omega)
        g = fj.residual_amplitude_coefficients(fj.HOTP(eps6[0], t_f[0]).coefficients, omega,
                                               t_f[0])
    assert a.shape == c.shape == eps6.shape
    assert_finite(a, c, g)
    # |∫ p' e^{-iβτ}| <= ∫ |p'| = 1 for a monotonic plan (|ε6| <= 10), and A >= 0
    assert np.all(a >= 0) and np.all(a <= 1.0 + 1e-9)
    assert np.all(c >= 0) and np.all(c <= 1.0 + 1e-9)
    assert abs(float(g) - a[0]) <= 1e-9


@VALID
@given(reals(-10.0, 10.0), reals(1e-2, 50.0), reals(-3.0, 3.0), reals(-3.0, 3.0), PLANT)
def test_residual_vibration_valid(eps6, t_f, start, end, plant):
    COUNTS["residual_vibration"] += 1
    p = fj.JointParams(**plant)
    if start == end:  # documented: the residual per unit move is undefined for no move
        assert_rejects(fj.residual_vibration, fj.HOTP(eps6, t_f, start, end), p)
        return
    with numerics():
        r = fj.residual_vibration(fj.HOTP(eps6, t_f, start, end), p)
    assert_finite(r.normalized, r.rad)
    assert r.rad == pytest.approx(r.normalized * abs(end - start), abs=1e-12)


@INVALID
@given(st.data())
def test_residual_vibration_invalid(data):
    COUNTS["residual_vibration"] += 1
    case = data.draw(st.sampled_from(["omega", "trajectory"]))
    if case == "omega":
        assert_rejects(fj.residual_vibration, fj.HOTP(0.0, 3.0), data.draw(non_positive()))
    else:
        assert_rejects(fj.residual_vibration, data.draw(NOT_A_FINITE_REAL),
                       fj.JointParams.paper())


@INVALID
@given(st.data())
def test_residual_functions_invalid(data):
    COUNTS["hotp_residual/cubic_residual/residual_amplitude_coefficients"] += 1
    fn = data.draw(st.sampled_from(["hotp", "cubic", "coef"]))
    bad = data.draw(st.one_of(
        st.just(0.0), reals(-1e12, -1e-300), NON_FINITE, st.none(), st.booleans(),
        st.text(max_size=4).filter(_not_a_number), st.just([]),
        st.complex_numbers(allow_nan=False, allow_infinity=False, min_magnitude=1e-3),
        st.lists(reals(1e-3, 1e3), max_size=3).flatmap(
            lambda v: st.sampled_from([math.nan, math.inf, -1.0, 0.0]).map(lambda b: v + [b]))))
    which = data.draw(st.sampled_from(["t_f", "omega"]))
    args = {"t_f": 3.0, "omega": math.sqrt(15.0)} | {which: bad}
    if fn == "hotp":
        assert_rejects(fj.hotp_residual, 0.1, args["t_f"], args["omega"])
    elif fn == "cubic":
        assert_rejects(fj.cubic_residual, args["t_f"], args["omega"])
    else:
        assert_rejects(fj.residual_amplitude_coefficients, [0.0, 0.0, 3.0, -2.0],
                       args["omega"], args["t_f"])


# ---------------------------------------------------------------- HOTP optimisation, eq. 45
@VALID
@given(st.tuples(reals(-10.0, 9.0), reals(1e-3, 1.0)), st.tuples(reals(0.01, 4.0),
       reals(1e-2, 2.0)), st.integers(1, 6), st.integers(1, 4), st.integers(0, 2**32))
def test_optimize_hotp_valid(e6, tf, n, iters, seed):
    COUNTS["optimize_hotp"] += 1
    eps6_bounds = (e6[0], e6[0] + e6[1])
    tf_bounds = (tf[0], tf[0] + tf[1])
    p = fj.JointParams.paper()
    with numerics():
        opt = fj.optimize_hotp(p, eps6_bounds=eps6_bounds, tf_bounds=tf_bounds, n_particles=n,
                               iterations=iters, rng=seed)
    assert_finite(opt.eps6, opt.t_f, opt.residual_normalized)
    assert eps6_bounds[0] <= opt.eps6 <= eps6_bounds[1]
    assert tf_bounds[0] <= opt.t_f <= tf_bounds[1]
    # the reported residual is the closed form at the reported optimum
    assert opt.residual_normalized == pytest.approx(
        float(fj.hotp_residual(opt.eps6, opt.t_f, p.omega)), abs=1e-12)


@INVALID
@given(st.data())
def test_optimize_hotp_invalid(data):
    COUNTS["optimize_hotp"] += 1
    p = fj.JointParams.paper()
    case = data.draw(st.sampled_from(["params", "eps6_bounds", "tf_bounds", "tf_zero",
                                      "n_particles", "iterations", "rng"]))
    kw = {"n_particles": 3, "iterations": 2, "rng": 0}
    if case == "params":
        assert_rejects(fj.optimize_hotp, data.draw(st.one_of(st.integers(), st.text())), **kw)
        return
    if case in ("eps6_bounds", "tf_bounds"):
        lo = data.draw(reals(0.1, 5.0))
        kw[case] = data.draw(st.one_of(st.just((lo, lo)), st.just((lo + 1.0, lo)),
                                       st.just((math.nan, lo)), st.just((lo,)), st.none()))
    elif case == "tf_zero":
        kw["tf_bounds"] = (data.draw(st.one_of(st.just(0.0), reals(-10.0, -1e-9))), 5.0)
    elif case in ("n_particles", "iterations"):
        kw[case] = data.draw(st.one_of(st.integers(-100, 0), st.text(max_size=2)))
    else:
        kw["rng"] = data.draw(st.one_of(st.integers(-10**6, -1), st.text(min_size=1)))
    assert_rejects(fj.optimize_hotp, p, **kw)


@pytest.mark.parametrize("name", ["particles", "iteration", "seed"])
def test_optimize_hotp_unknown_option_named(name):
    err = assert_rejects(fj.optimize_hotp, fj.JointParams.paper(), iterations=1, **{name: 1})
    assert isinstance(err, UnknownOptionError) and "did you mean" in str(err)


@VALID
@given(reals(-10.0, 10.0), reals(1e-2, 8.0), reals(1e-2, 8.0),
       st.sampled_from(["printed", "first_line"]))
def test_eq45_literal_and_quintic_zeros_valid(eps6, t_f, omega, reading):
    COUNTS["eq45_literal/quintic_zero_times"] += 1
    with numerics():
        a = fj.eq45_literal(eps6, t_f, omega, reading=reading)
        z = fj.quintic_zero_times(omega, t_f)
    assert_finite(a, z)
    assert np.all(z > 0) and np.all(z <= t_f) and np.all(np.diff(z) > 0)
    if z.size:  # exact zeros of the corrected residual of the quintic
        assert np.all(fj.hotp_residual(0.0, z, omega) <= 1e-9)


@settings(max_examples=30, deadline=None)
@given(st.one_of(st.just(0.0), reals(-10.0, -1e-3), NON_FINITE, st.just("x"), st.none()))
def test_eq45_literal_invalid(bad):
    assert_rejects(fj.eq45_literal, 0.1, bad, math.sqrt(15.0))


@INVALID
@given(st.data())
def test_quintic_zero_times_invalid(data):
    COUNTS["eq45_literal/quintic_zero_times"] += 1
    which = data.draw(st.sampled_from(["omega", "t_max"]))
    args = {"omega": math.sqrt(15.0), "t_max": 10.0} | {which: data.draw(non_positive())}
    assert_rejects(fj.quintic_zero_times, args["omega"], args["t_max"])


# ---------------------------------------------------------------- plant dynamics
@settings(max_examples=N_VALID + N_INVALID, deadline=None)
@given(PLANT, st.lists(reals(-10.0, 10.0), min_size=4, max_size=4), reals(-1e3, 1e3),
       reals(-1e2, 1e2))
def test_dynamics_valid(plant, x, tau, d):
    COUNTS["dynamics"] += 1
    p = fj.JointParams(**plant)
    with numerics():
        dx = fj.dynamics(0.0, np.array(x), tau, p, d)
    assert dx.shape == (4,)
    assert_finite(dx)
    assert dx[0] == x[1] and dx[2] == x[3]


# ---------------------------------------------------------------- PSO
def _sphere(centre):
    def f(x):
        return np.sum((x - centre) ** 2, axis=1)
    return f


@VALID
@given(st.lists(st.tuples(reals(-1e3, 1e3), reals(1e-3, 1e3)), min_size=1, max_size=3),
       st.integers(1, 6), st.integers(1, 4), st.integers(0, 2**32), reals(0.0, 1.0))
def test_pso_valid(boxes, n, iters, seed, frac):
    COUNTS["pso"] += 1
    bounds = [(lo, lo + w) for lo, w in boxes]
    centre = np.array([lo + frac * w for lo, w in boxes])
    with numerics():
        res = fj.pso(_sphere(centre), bounds, n_particles=n, iterations=iters, rng=seed)
    x = np.asarray(res.best_position)
    assert_finite(x, res.best_cost, res.history)
    b = np.array(bounds)
    assert np.all(x >= b[:, 0]) and np.all(x <= b[:, 1])
    hist = np.asarray(res.history)
    assert np.all(np.diff(hist) <= 0)  # the global best never gets worse
    assert res.best_cost == pytest.approx(float(_sphere(centre)(x[None, :])[0]), abs=1e-9)
    assert res.seed == seed and res.n_evaluations == n * (iters + 1)


@INVALID
@given(st.data())
def test_pso_invalid(data):
    COUNTS["pso"] += 1
    good = {"n_particles": 3, "iterations": 2, "rng": 0}
    case = data.draw(st.sampled_from(["bounds", "n_particles", "iterations", "w_start", "c1",
                                      "rng", "objective_nan", "objective"]))
    f = _sphere(np.zeros(1))
    if case == "bounds":
        lo = data.draw(reals(-10, 10))
        bad = data.draw(st.one_of(
            st.just([(lo, lo)]), reals(0, 10).map(lambda w: [(lo + w + 1e-3, lo)]),
            st.just([(math.nan, 1.0)]), st.just([(0.0, math.inf)]), st.just([]),
            st.just("ab"), st.just([(1.0,)])))
        assert_rejects(fj.pso, f, bad, **good)
    elif case in ("n_particles", "iterations"):
        bad = data.draw(st.one_of(st.integers(-10**6, 0), st.floats(0.1, 9.9).filter(
            lambda v: not v.is_integer()), NON_FINITE, st.text(max_size=2)))
        assert_rejects(fj.pso, f, [(0.0, 1.0)], **(good | {case: bad}))
    elif case in ("w_start", "c1"):
        bad = data.draw(st.one_of(reals(-1e6, -1e-9), NOT_A_FINITE_REAL))
        assert_rejects(fj.pso, f, [(0.0, 1.0)], **(good | {case: bad}))
    elif case == "rng":
        bad = data.draw(st.one_of(st.integers(-10**9, -1), st.text(min_size=1, max_size=3),
                                  st.floats(allow_nan=True).filter(lambda v: not v.is_integer()
                                                                   if math.isfinite(v) else True)))
        assert_rejects(fj.pso, f, [(0.0, 1.0)], **(good | {"rng": bad}))
    elif case == "objective_nan":
        assert_rejects(fj.pso, lambda x: np.full(x.shape[0], np.nan), [(0.0, 1.0)], **good)
    else:
        assert_rejects(fj.pso, data.draw(st.one_of(st.none(), st.integers(), st.text())),
                       [(0.0, 1.0)], **good)


# ---------------------------------------------------------------- controllers
FIXED = st.fixed_dictionaries({
    "alpha": reals(0.05, 0.95), "xi": reals(0.01, 0.36), "T_e": reals(0.05, 2.0),
    "alpha_s": reals(0.05, 0.95)}).flatmap(
        lambda d: reals(d["T_e"] * 1.01 + 1e-3, d["T_e"] + 5.0).map(lambda ts: d | {"T_s": ts}))
FINITE = st.fixed_dictionaries({
    "q1": reals(0.1, 200.0), "q2": reals(0.1, 200.0), "alpha1": reals(0.05, 0.95),
    "alpha2": reals(0.05, 0.95), "kappa1": reals(0.1, 10.0), "kappa2": reals(0.1, 10.0),
    "omega": reals(1.0, 100.0)})
STATE = st.lists(reals(-5.0, 5.0), min_size=4, max_size=4)
REF = st.lists(reals(-5.0, 5.0), min_size=3, max_size=3)


@VALID
@given(st.one_of(FIXED.map(lambda k: ("fixed", k)), FINITE.map(lambda k: ("finite", k))),
       STATE, REF, reals(-5.0, 5.0), PLANT)
def test_controllers_valid(spec, x, ref, z, plant):
    COUNTS["FixedTimeNTSMC/FiniteTimeNTSMC"] += 1
    kind, kw = spec
    ctrl = fj.FixedTimeNTSMC(**kw) if kind == "fixed" else fj.FiniteTimeNTSMC(**kw)
    zz = None if ctrl.n_states == 0 else np.full(ctrl.n_states, z)
    with numerics():
        out = ctrl.evaluate_state(0.0, np.array(x), np.array(ref), zz,
                                  model=fj.JointParams(**plant))
    assert_finite(out.u, out.s, out.z_dot)


@INVALID
@given(st.data())
def test_controllers_invalid(data):
    COUNTS["FixedTimeNTSMC/FiniteTimeNTSMC"] += 1
    case = data.draw(st.sampled_from(["fixed_gain", "fixed_ts", "finite_gain", "evaluate"]))
    if case == "fixed_gain":
        name = data.draw(st.sampled_from(["alpha", "alpha_s", "xi", "T_e", "T_s"]))
        bad = data.draw(st.one_of(non_positive(), reals(1.0, 1e6) if name.startswith("alpha")
                                  else st.nothing()))
        assert_rejects(fj.FixedTimeNTSMC, **{name: bad})
    elif case == "fixed_ts":
        te = data.draw(reals(0.01, 10.0))
        ts = data.draw(reals(1e-3, te))
        err = assert_rejects(fj.FixedTimeNTSMC, T_e=te, T_s=ts)
        assert "T_s must be > T_e" in str(err)
    elif case == "finite_gain":
        name = data.draw(st.sampled_from(["q1", "q2", "alpha1", "alpha2", "kappa1", "kappa2",
                                          "omega"]))
        bad = data.draw(st.one_of(non_positive(), reals(1.0, 1e6) if name.startswith("alpha")
                                  else st.nothing()))
        assert_rejects(fj.FiniteTimeNTSMC, **{name: bad})
    else:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DoubtfulSettingWarning)  # paper's xi = 0.55
            ctrl = data.draw(st.sampled_from([fj.FiniteTimeNTSMC(), fj.FixedTimeNTSMC()]))
        which = data.draw(st.sampled_from(["x", "ref", "batch", "params"]))
        x, ref, p = np.zeros(4), np.zeros(3), fj.JointParams.paper()
        if which == "x":
            x = data.draw(st.one_of(st.just([0.0, 0.0, math.nan, 0.0]), st.just([0.0] * 3),
                                    st.just("abcd"), st.just([0.0, math.inf, 0.0, 0.0])))
        elif which == "ref":
            ref = data.draw(st.one_of(st.just([0.0, 0.0]), st.just([math.nan, 0.0, 0.0]),
                                      st.just(np.zeros((4, 2)))))
        elif which == "batch":  # ref (3, 2) does not broadcast with a batch of 3 states
            x, ref = np.zeros((3, 4)), np.zeros((3, 2))
        else:
            p = data.draw(WRONG_TYPE)
        assert_rejects(ctrl.evaluate_state, 0.0, x, ref, None, model=p)


# ---------------------------------------------------------------- simulate
@VALID
@given(st.one_of(FIXED.map(lambda k: fj.FixedTimeNTSMC(**k)),
                 FINITE.map(lambda k: fj.FiniteTimeNTSMC(**k))),
       reals(0.0, 1.0), reals(0.5, 5.0), reals(-0.5, 1.0), reals(-0.5, 1.0),
       reals(0.02, 0.2), st.integers(2, 8))
def test_simulate_valid(ctrl, eps6, t_f, start, end, span, steps):
    """Short horizons, coarse steps: the result is finite or the run stops loudly."""
    COUNTS["simulate"] += 1
    ref = fj.HOTP(eps6, t_f, start, end)
    with numerics():
        try:
            res = fj.simulate(fj.JointParams.paper(), ctrl, ref, t_span=(0.0, span),
                              dt=span / steps)
        except SimulationDivergedError as exc:  # documented loud failure, with time + quantity
            assert exc.time is not None and 0.0 <= exc.time <= span + 1e-9 and exc.quantity
            assert exc.quantity in str(exc) and "dt" in str(exc)  # names quantity and a fix
            COUNTS["simulate (diverged, reported)"] += 1
            return
    assert_finite(res.t, res.x, res.u, res.s, res.e1, res.e2, res.E, res.tau)
    assert res.t[0] == 0.0 and res.t[-1] == pytest.approx(span, abs=1e-12)


@INVALID
@given(st.data())
def test_simulate_invalid(data):
    COUNTS["simulate"] += 1
    p, c, r = fj.JointParams.paper(), fj.FiniteTimeNTSMC(), fj.HOTP(0.0, 1.0)
    kw = {"t_span": (0.0, 0.1), "dt": 0.01}
    case = data.draw(st.sampled_from(["dt", "dt_big", "t_span", "method", "option", "x0",
                                      "params", "controller", "reference", "max_abs_state",
                                      "save_every"]))
    if case == "dt":                    # None is the documented default ("auto"), not invalid
        kw["dt"] = data.draw(non_positive().filter(lambda v: v is not None))
    elif case == "dt_big":
        kw["dt"] = data.draw(reals(0.1000001, 1e6))
    elif case == "t_span":
        a = data.draw(reals(-10, 10))
        kw["t_span"] = data.draw(st.one_of(st.just((a, a)), reals(1e-3, 10).map(
            lambda w: (a + w, a)), st.just((0.0, math.nan)), st.just((0.0,)), st.just("ab")))
    elif case == "method":
        kw["solver"] = data.draw(st.one_of(st.text(max_size=6).filter(
            lambda m: m not in ("rk4", "scipy", "auto")), st.integers()))
    elif case == "option":
        name = data.draw(st.sampled_from(["dtt", "metod", "tspan", "seed", "x_0"]))
        kw[name] = 1.0
    elif case == "x0":
        kw["x0"] = data.draw(st.one_of(st.just([0.0, 0.0, math.nan, 0.0]), st.just([0.0] * 3),
                                       st.just(np.zeros((2, 2, 4))), st.just("nowhere"),
                                       st.just([0.0, 0.0, math.inf, 0.0])))
    elif case == "params":
        p = data.draw(WRONG_TYPE)
    elif case == "controller":
        c = data.draw(st.one_of(WRONG_TYPE, st.just([])))
    elif case == "reference":
        r = data.draw(st.one_of(WRONG_TYPE, st.just([])))
    elif case == "max_abs_state":
        kw["max_abs_state"] = data.draw(non_positive().filter(lambda v: v is not None))
    else:
        kw["save_every"] = data.draw(st.one_of(st.integers(-100, 0), st.text(max_size=2)))
    assert_rejects(fj.simulate, p, c, r, **kw)


# ---------------------------------------------------------------- metrics, disturbance
SERIES = st.integers(2, 12).flatmap(lambda n: st.tuples(
    st.lists(reals(1e-3, 1.0), min_size=n, max_size=n).map(lambda d: np.cumsum(d)),
    st.lists(reals(-1e3, 1e3), min_size=n, max_size=n).map(np.array)))


@VALID
@given(SERIES, reals(1e-6, 10.0), reals(0.0, 1.0))
def test_metrics_valid(series, tol, frac):
    COUNTS["metrics"] += 1
    t, y = series
    # t[0] + 1.0·(t[-1] − t[0]) can round one ulp past t[-1]: clip (the metric rightly
    # rejects a t_f after the last sample)
    t_f = min(float(t[0] + frac * (t[-1] - t[0])), float(t[-1]))
    with numerics():
        conv = fj.metrics.convergence_time(t, y, tol)
        mean, amp = fj.metrics.residual_vibration(t, y, t_f)
        peak = fj.metrics.peak_abs(y)
        chat = fj.metrics.chattering_index(y)
        err = fj.metrics.iae(t, y)
    # None means "never settled": consistent with the last sample
    assert (conv is None) == (abs(y[-1]) >= tol)
    if conv is not None:
        assert np.all(np.abs(y[t >= conv]) < tol)
    assert_finite(mean, amp, peak, chat, err)
    assert peak == np.max(np.abs(y)) and amp >= 0 and err >= 0 and chat >= 0


@INVALID
@given(st.data())
def test_metrics_invalid(data):
    COUNTS["metrics"] += 1
    t = np.linspace(0.0, 1.0, 11)
    y = np.zeros(11)
    case = data.draw(st.sampled_from(["t_order", "t_nan", "shape", "tol", "t_f"]))
    if case == "t_order":
        i = data.draw(st.integers(1, 10))
        t = t.copy()
        t[i] = t[i - 1] - data.draw(reals(0.0, 1.0))
        assert_rejects(fj.metrics.convergence_time, t, y)
    elif case == "t_nan":
        t = t.copy()
        t[data.draw(st.integers(0, 10))] = data.draw(NON_FINITE)
        assert_rejects(fj.metrics.iae, t, y)
    elif case == "shape":
        n = data.draw(st.integers(0, 30).filter(lambda k: k != 11))
        assert_rejects(fj.metrics.residual_vibration, t, np.zeros(n), 0.5)
    elif case == "tol":
        assert_rejects(fj.metrics.convergence_time, t, y, data.draw(non_positive()))
    else:
        bad = data.draw(st.one_of(reals(1.0000001, 1e6), NOT_A_FINITE_REAL))
        assert_rejects(fj.metrics.residual_vibration, t, y, bad)


@settings(max_examples=50, deadline=None)
@given(st.sampled_from(["convergence_time", "residual_vibration", "peak_abs",
                        "chattering_index", "iae"]), st.integers(0, 10), NON_FINITE)
def test_metrics_reject_non_finite_series(name, i, bad):
    t = np.linspace(0.0, 1.0, 11)
    y = np.zeros(11)
    y[i] = bad
    fn = getattr(fj.metrics, name)
    args = {"convergence_time": (t, y), "residual_vibration": (t, y, 0.0), "peak_abs": (y,),
            "chattering_index": (y,), "iae": (t, y)}[name]
    assert_rejects(fn, *args)


@VALID
@given(reals(-1e3, 1e3), reals(-10.0, 10.0),
       st.lists(st.tuples(reals(-1e2, 1e2), reals(0.0, 1e3), reals(-10.0, 10.0)), max_size=5),
       st.lists(reals(-100.0, 100.0), min_size=1, max_size=8))
def test_disturbance_valid(step, t_step, sines, times):
    COUNTS["Disturbance"] += 1
    d = fj.Disturbance(step_amplitude=step, step_time=t_step,
                       sin_amplitudes=[a for a, _, _ in sines],
                       sin_frequencies=[w for _, w, _ in sines],
                       sin_phases=[p for _, _, p in sines])
    with numerics():
        v = d(np.array(times))
    assert_finite(v)
    assert np.all(np.abs(v) <= abs(step) + sum(abs(a) for a, _, _ in sines) + 1e-9)


@INVALID
@given(st.data())
def test_disturbance_invalid(data):
    COUNTS["Disturbance"] += 1
    case = data.draw(st.sampled_from(["step", "freq", "lengths", "band", "rms"]))
    if case == "step":
        key = data.draw(st.sampled_from(["step_amplitude", "step_time"]))
        assert_rejects(fj.Disturbance, **{key: data.draw(NOT_A_FINITE_REAL)})
    elif case == "freq":
        assert_rejects(fj.Disturbance, sin_amplitudes=[1.0],
                       sin_frequencies=[data.draw(st.one_of(reals(-1e6, -1e-9), NON_FINITE))])
    elif case == "lengths":
        n = data.draw(st.integers(0, 4))
        assert_rejects(fj.Disturbance, sin_amplitudes=[1.0] * n,
                       sin_frequencies=[1.0] * (n + 1))
    elif case == "band":
        lo = data.draw(reals(0.1, 10.0))
        assert_rejects(fj.Disturbance.band_limited, 1.0, lo, lo * 0.5)
    else:
        assert_rejects(fj.Disturbance.band_limited, data.draw(non_positive()), 1.0, 2.0)


def test_disturbance_negative_seed_rejected():
    assert_rejects(fj.Disturbance.band_limited, 1.0, 1.0, 2.0, rng=-1)


# ---------------------------------------------------------------- config
CONFIG_VALUE = st.one_of(st.floats(), st.integers(-10**6, 10**6), st.text(max_size=6),
                         st.booleans(), st.lists(st.floats(), max_size=3))


@VALID
@given(st.sampled_from(["track", "optimize", "montecarlo"]), st.data())
def test_config_valid(command, data):
    COUNTS["parse_config"] += 1
    from flexjoint.config import COMMAND_SECTIONS, SCHEMA, command_keys, resolved_config

    cfg = {}
    for section in data.draw(st.sets(st.sampled_from(COMMAND_SECTIONS[command]))):
        keys = data.draw(st.sets(st.sampled_from(command_keys(command, section))))
        cfg[section] = {k: SCHEMA[section][k].default for k in keys
                        if SCHEMA[section][k].default is not None}  # None: "not given"
    # keys of the other controller kind (or eps6 of a non-HOTP plan) are rejected, not
    # dropped: keep only those that apply to the drawn selection
    from flexjoint.config import _applies

    cfg = {s: {k: v for k, v in t.items() if _applies(command, cfg, s, k)}
           for s, t in cfg.items()}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        out = parse_config(cfg, command)
    assert out == cfg
    full = resolved_config(command, out)
    assert set(full) == {"command", *COMMAND_SECTIONS[command]}


@INVALID
@given(st.sampled_from(["track", "optimize", "montecarlo", "vibration"]),
       st.dictionaries(st.text(max_size=8), st.dictionaries(st.text(max_size=8), CONFIG_VALUE,
                                                            max_size=3), min_size=1, max_size=3))
def test_config_random_tables_never_crash(command, cfg):
    """Random tables: either accepted (then valid) or a documented error; never a crash."""
    COUNTS["parse_config"] += 1
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        try:
            out = parse_config(cfg, command)
        except DOCUMENTED as exc:
            assert str(exc)
            return
        assert parse_config(out, command) == out  # accepted (e.g. empty tables): idempotent


# ---------------------------------------------------------------- tally
def test_zz_every_entry_point_took_at_least_1000_inputs():
    """Runs last (file order): the tally of the tests above."""
    print("\nfuzzed inputs per entry point:")
    for name, n in sorted(COUNTS.items()):
        print(f"  {name}: {n}")
    if len(COUNTS) < 5:
        pytest.skip("fuzz tests were deselected")
    for name, n in COUNTS.items():
        if "diverged" in name:
            continue  # a subset of the simulate inputs, reported not floored
        assert n >= FLOOR, f"{name} took only {n} fuzzed inputs"
