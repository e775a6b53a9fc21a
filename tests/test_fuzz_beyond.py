"""Property-based fuzzing of the 'beyond the paper' planners (flatness, input shaping,
zero-residual polynomial families): valid inputs give finite results with the planner's
defining property; invalid inputs raise a documented flexjoint error and nothing else.
Counts are tallied like in ``test_fuzz.py`` (``pytest -s`` prints them)."""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import flexjoint as fj
from flexjoint import InvalidParameterError
from flexjoint.trajectories.families import zero_residual_plan
from flexjoint.trajectories.flatness import FlatnessTrajectory
from flexjoint.trajectories.shaping import ShapedTrajectory, ei_shaper, zv_shaper, zvd_shaper
from test_fuzz import (  # helpers shared with the core fuzz file (tests/ is on sys.path)
    NON_FINITE,
    NOT_A_FINITE_REAL,
    PLANT,
    WRONG_TYPE,
    assert_finite,
    assert_rejects,
    non_positive,
    numerics,
    reals,
)

pytestmark = pytest.mark.slow  # slow tier (README, Run the tests)

COUNTS: Counter[str] = Counter()
FAST = settings(max_examples=500, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


# ---------------------------------------------------------------- flatness
@FAST
@given(reals(0.1, 20.0), reals(-2.0, 2.0), reals(-2.0, 2.0), PLANT,
       st.lists(reals(-0.5, 1.5), min_size=1, max_size=6), st.integers(0, 4))
def test_flatness_valid(t_f, eta0, etaf, plant, frac, order):
    COUNTS["FlatnessTrajectory"] += 1
    p = fj.JointParams(**plant)
    with numerics():
        tr = FlatnessTrajectory(t_f, eta0, etaf, params=p)
        y = tr.evaluate(np.array(frac) * t_f, order=order)
        tau = tr.feedforward_torque(np.array(frac) * t_f)
    assert y.shape == (order + 1, len(frac))
    assert_finite(y, tau)
    # rest-to-rest: the link plan hits its end points
    assert tr.link(0.0) == pytest.approx(eta0, abs=1e-12)
    assert tr.link(t_f) == pytest.approx(etaf, abs=1e-9 * (1 + abs(etaf) + abs(eta0)))


@FAST
@given(st.data())
def test_flatness_invalid(data):
    COUNTS["FlatnessTrajectory"] += 1
    p = fj.JointParams.paper()
    case = data.draw(st.sampled_from(["t_f", "eta0", "etaf", "params", "order"]))
    if case == "t_f":
        assert_rejects(FlatnessTrajectory, data.draw(non_positive()), params=p)
    elif case in ("eta0", "etaf"):
        assert_rejects(FlatnessTrajectory, 3.0, **{case: data.draw(NOT_A_FINITE_REAL)},
                       params=p)
    elif case == "params":
        assert_rejects(FlatnessTrajectory, 3.0, params=data.draw(WRONG_TYPE))
    else:
        bad = data.draw(st.one_of(st.integers(5, 50), st.integers(-50, -1)))
        assert_rejects(FlatnessTrajectory(3.0, params=p).evaluate, [1.0], order=bad)


# ---------------------------------------------------------------- input shaping
@FAST
@given(reals(0.1, 100.0), reals(0.0, 0.9), st.sampled_from(["zv", "zvd"]), reals(0.1, 10.0),
       st.lists(reals(-0.5, 3.0), min_size=1, max_size=6))
def test_shapers_valid(omega, zeta, kind, t_f, frac):
    COUNTS["zv/zvd/ei_shaper + ShapedTrajectory"] += 1
    with numerics():
        sh = (zv_shaper if kind == "zv" else zvd_shaper)(omega, zeta)
        amps, times = np.asarray(sh.amplitudes), np.asarray(sh.times)
        vib = sh.percentage_vibration(omega, zeta)
        tr = ShapedTrajectory(fj.HOTP(0.0, t_f, 0.0, 1.0), sh)
        y = tr.evaluate(np.array(frac) * tr.t_f, order=2)
    assert_finite(amps, times, vib, y)
    assert amps.sum() == pytest.approx(1.0, abs=1e-12) and np.all(amps > 0)
    assert np.all(np.diff(times) >= 0) and times[0] == 0.0
    assert float(vib) <= 1e-9  # zero residual at the design frequency
    assert tr.t_f == pytest.approx(t_f + sh.duration, abs=1e-12)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(reals(0.5, 50.0), reals(0.0, 0.5), reals(0.01, 0.2))
def test_ei_shaper_valid(omega, zeta, vtol):
    COUNTS["zv/zvd/ei_shaper + ShapedTrajectory"] += 1
    try:
        with numerics():
            sh = ei_shaper(omega, zeta, vtol=vtol)
            vib = sh.percentage_vibration(omega, zeta)
    except InvalidParameterError as exc:  # documented: solver failure is reported
        assert "vtol" in str(exc) or "ei" in str(exc).lower()
        return
    assert_finite(sh.amplitudes, sh.times, vib)
    assert float(np.sum(sh.amplitudes)) == pytest.approx(1.0, abs=1e-9)
    assert float(vib) == pytest.approx(vtol, abs=1e-6)


@FAST
@given(st.data())
def test_shapers_invalid(data):
    COUNTS["zv/zvd/ei_shaper + ShapedTrajectory"] += 1
    fn = data.draw(st.sampled_from([zv_shaper, zvd_shaper, ei_shaper]))
    case = data.draw(st.sampled_from(["omega", "zeta", "shaped"]))
    if case == "omega":
        assert_rejects(fn, data.draw(non_positive()))
    elif case == "zeta":
        bad = data.draw(st.one_of(reals(-10.0, -1e-12), reals(1.0, 10.0), NOT_A_FINITE_REAL))
        assert_rejects(fn, 3.0, bad)
    else:
        bad = data.draw(WRONG_TYPE)
        assert_rejects(ShapedTrajectory, fj.HOTP(0.0, 2.0), bad)


# ---------------------------------------------------------------- zero-residual families
@FAST
@given(reals(0.5, 30.0), reals(0.5, 20.0), st.booleans(),
       st.sampled_from(["min_acceleration", "min_norm"]))
def test_zero_residual_plan_valid(t_f, omega, robust, objective):
    COUNTS["zero_residual_plan"] += 1
    try:
        with numerics():
            plan = zero_residual_plan(t_f, omega, robust=robust, objective=objective)
            tr = plan.trajectory(0.0, 1.0)
            amp = fj.residual_vibration(tr, omega).normalized
            y = tr.evaluate(np.linspace(0.0, t_f, 7), order=2)
    except InvalidParameterError as exc:  # documented: singular conditions at some ω·t_f
        assert "singular" in str(exc)
        COUNTS["zero_residual_plan (singular, reported)"] += 1
        return
    c = tr.coefficients
    assert_finite(c, amp, y)
    # the defining property: no residual vibration at the design frequency
    assert amp <= 1e-12 * (1.0 + np.abs(c).sum()) * (1e3 if robust else 1.0)
    # rest to rest: p(0) = 0, p(1) = 1, p'(0) = p'(1) = 0
    assert abs(c[0]) <= 1e-12 and abs(c.sum() - 1.0) <= 1e-9 * (1 + np.abs(c).sum())


@FAST
@given(st.data())
def test_zero_residual_plan_invalid(data):
    COUNTS["zero_residual_plan"] += 1
    case = data.draw(st.sampled_from(["t_f", "omega", "degree", "objective"]))
    if case in ("t_f", "omega"):
        kw = {"t_f": 3.0, "omega": math.sqrt(15.0)} | {case: data.draw(non_positive())}
        assert_rejects(zero_residual_plan, kw["t_f"], kw["omega"])
    elif case == "degree":
        bad = data.draw(st.one_of(st.integers(-5, 6), st.integers(13, 100),
                                  st.floats(7.1, 11.9).filter(lambda v: not v.is_integer()),
                                  st.text(max_size=2)))
        assert_rejects(zero_residual_plan, 3.0, math.sqrt(15.0), degree=bad)
    else:
        bad = data.draw(st.one_of(st.text(max_size=8).filter(
            lambda s: s not in ("min_acceleration", "min_norm")), st.none(), st.integers()))
        assert_rejects(zero_residual_plan, 3.0, math.sqrt(15.0), objective=bad)


# ---------------------------------------------------------------- Monte Carlo configuration
MC_VALID = st.fixed_dictionaries({
    "n_samples": st.integers(1, 10**6), "spread": reals(0.0, 0.99),
    "distribution": st.sampled_from(["uniform", "normal"]),
    "perturb": st.sets(st.sampled_from(["K", "J_m", "J_l", "Mgl"])).map(tuple),
    "step_amplitude": reals(0.0, 10.0), "sin_amplitude": reals(0.0, 10.0),
    "noise_rms": reals(0.0, 10.0), "noise_components": st.integers(1, 8),
    "dt": reals(1e-5, 0.01), "chunk_size": st.integers(1, 1000),
    "x0": st.sampled_from(["rest_at_zero", "on_reference"])})


@FAST
@given(MC_VALID, st.integers(1, 6), st.integers(0, 2**32))
def test_montecarlo_config_and_sampling_valid(kw, size, seed):
    from flexjoint.studies.montecarlo import MonteCarloConfig, sample_inputs

    COUNTS["MonteCarloConfig/sample_inputs"] += 1
    cfg = MonteCarloConfig(**kw)
    nominal = fj.JointParams.paper()
    with numerics():
        a = sample_inputs(cfg, nominal, np.random.default_rng(seed), size)
        b = sample_inputs(cfg, nominal, np.random.default_rng(seed), size)
    for name, arr in a.items():
        assert_finite(arr)
        assert arr.shape[0] == size and arr.tobytes() == b[name].tobytes()  # seeded
    s = cfg.spread
    for name in ("K", "J_m", "J_l", "Mgl"):
        nom = getattr(nominal, name)
        if name not in cfg.perturb or s == 0:
            assert np.all(a[name] == nom)
        else:  # within the documented support (uniform ±s, normal truncated at ±1.5 s)
            width = s if cfg.distribution == "uniform" else 1.5 * s
            assert np.all(np.abs(a[name] / nom - 1.0) <= width * (1 + 1e-12) + 1e-14)


@FAST
@given(st.data())
def test_montecarlo_config_invalid(data):
    from flexjoint.studies.montecarlo import MonteCarloConfig

    COUNTS["MonteCarloConfig/sample_inputs"] += 1
    name = data.draw(st.sampled_from(["n_samples", "spread", "distribution", "perturb",
                                      "step_amplitude", "noise_rms", "dt", "chunk_size",
                                      "x0", "sin_band", "noise_components"]))
    bad = {
        "n_samples": st.one_of(st.integers(-10**6, 0), st.text(max_size=2)),
        "spread": st.one_of(reals(1.0, 1e6), reals(-1e6, -1e-9), NON_FINITE),
        "distribution": st.text(max_size=8).filter(lambda v: v not in ("uniform", "normal")),
        "perturb": st.just(("K", "Jl")),
        "step_amplitude": st.one_of(reals(-1e6, -1e-9), NOT_A_FINITE_REAL),
        "noise_rms": st.one_of(reals(-1e6, -1e-9), NON_FINITE),
        "dt": st.one_of(reals(0.0100001, 1e3), non_positive()),
        "chunk_size": st.integers(-100, 0),
        "x0": st.text(max_size=6),
        "sin_band": st.one_of(st.just((2.0, 1.0)), st.just((0.0, 1.0)),
                              st.just((math.nan, 1.0))),
        "noise_components": st.integers(-10, 0),
    }[name]
    assert_rejects(MonteCarloConfig, **{name: data.draw(bad)})


def test_zz_counts():
    print("\nfuzzed inputs per entry point (beyond):")
    for name, n in sorted(COUNTS.items()):
        print(f"  {name}: {n}")
    if len(COUNTS) < 3:
        pytest.skip("fuzz tests were deselected")
    for name, n in COUNTS.items():
        if "reported" not in name:
            assert n >= 1000, f"{name} took only {n} fuzzed inputs"
