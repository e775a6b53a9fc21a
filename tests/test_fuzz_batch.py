"""Property-based fuzzing of the batch axis of ``simulate`` (sequences of plants, controllers,
references, initial states on the compiled kernels) and of ``sample_parameters``.

Valid inputs: finite results, or a documented loud failure (``SimulationDivergedError``
naming the time and the quantity; with ``on_failure="flag"`` a status per run). Invalid
inputs: a documented :mod:`flexjoint.errors` exception, never anything else. Counts are
printed by the last test (``pytest -s``).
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
from flexjoint.simulation.registry import available_backends
from test_fuzz import (  # helpers shared with the core fuzz file (tests/ is on sys.path)
    NON_FINITE,
    WRONG_TYPE,
    assert_finite,
    assert_rejects,
    non_positive,
    numerics,
    reals,
)

pytestmark = pytest.mark.slow  # slow tier (README, Run the tests)

COUNTS: Counter[str] = Counter()
SETTINGS = {"deadline": None, "suppress_health_check": [HealthCheck.too_slow]}


@settings(max_examples=500, **SETTINGS)
@given(st.integers(1, 50), reals(0.0, 0.99), st.tuples(reals(0.0, 0.5), reals(0.0, 0.5)),
       st.integers(0, 2**32))
def test_sample_parameters_valid(n, spread, e1_range, seed):
    COUNTS["sample_parameters"] += 1
    lo, hi = min(e1_range), max(e1_range)
    with numerics():
        a = fj.sample_parameters(n, spread=spread, e1_0_range=(lo, hi), rng=seed)
        b = fj.sample_parameters(n, spread=spread, e1_0_range=(lo, hi), rng=seed)
    e1 = np.asarray(a.e1_0)
    assert len(a.params) == n and e1.shape == (n,)
    assert_finite(e1)
    assert np.all(e1 >= lo) and np.all(e1 <= hi) and e1.tobytes() == np.asarray(b.e1_0).tobytes()
    nom = fj.JointParams.paper()
    for p in a.params:
        for name in ("K", "J_m", "J_l", "Mgl"):
            assert abs(getattr(p, name) / getattr(nom, name) - 1.0) <= spread + 1e-12


@settings(max_examples=500, **SETTINGS)
@given(st.data())
def test_sample_parameters_invalid(data):
    COUNTS["sample_parameters"] += 1
    case = data.draw(st.sampled_from(["n", "spread", "range", "rng", "nominal"]))
    if case == "n":
        assert_rejects(fj.sample_parameters, data.draw(st.one_of(st.integers(-100, 0),
                                                                 st.text(max_size=2))))
    elif case == "spread":
        bad = data.draw(st.one_of(reals(1.0, 1e6), reals(-1e6, -1e-9), NON_FINITE))
        assert_rejects(fj.sample_parameters, 3, spread=bad)
    elif case == "range":
        lo = data.draw(reals(0.0, 1.0))
        bad = data.draw(st.one_of(st.just((lo + 0.5, lo)), st.just((math.nan, lo)),
                                  st.just((lo,)), st.just((lo, math.inf))))
        assert_rejects(fj.sample_parameters, 3, e1_0_range=bad)
    elif case == "rng":
        bad = data.draw(st.one_of(st.integers(-10**6, -1), st.text(min_size=1, max_size=3)))
        assert_rejects(fj.sample_parameters, 3, rng=bad)
    else:
        assert_rejects(fj.sample_parameters, 3, nominal=data.draw(WRONG_TYPE.filter(
            lambda v: v is not None)))


@pytest.mark.parametrize("bad", ["ab", ("x", "x"), (math.nan, math.nan)])
def test_sample_parameters_text_range_rejected(bad):
    assert_rejects(fj.sample_parameters, 3, e1_0_range=bad)


@settings(max_examples=60, **SETTINGS)
@given(st.integers(1, 4), reals(0.0, 0.3), st.integers(0, 2**16),
       st.sampled_from(["fixed", "finite"]), reals(0.02, 0.2), st.integers(2, 10))
def test_simulate_batch_valid(n, spread, seed, kind, span, steps):
    COUNTS["simulate (batch)"] += 1
    sample = fj.sample_parameters(n, spread=spread, rng=seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", fj.DoubtfulSettingWarning)  # the paper's xi = 0.55
        ctrl = (fj.FixedTimeNTSMC(sample_time=0.0) if kind == "fixed" else
                fj.FiniteTimeNTSMC(sample_time=0.0))           # the continuous loop on RK4
    ref = fj.HOTP(4.2146e-3, 2.928, math.radians(5.0), math.radians(45.0))
    th = ref.start - np.asarray(sample.e1_0)
    x0 = np.stack([th, 0.0 * th, th, 0.0 * th], axis=-1)
    with numerics():
        res = fj.simulate(list(sample.params), [ctrl] * n, ref, model=sample.nominal, x0=x0,
                          t_span=(0.0, span), dt=span / steps, solver="rk4-compiled",
                          on_failure="flag")
    ok = np.asarray(res.status).reshape(-1) == 0
    for name in ("x", "u", "e1", "E"):
        arr = np.asarray(getattr(res, name))
        assert_finite(arr[..., ok, :] if name == "x" else arr[:, ok])


@settings(max_examples=1000, **SETTINGS)
@given(st.data())
def test_simulate_batch_invalid(data):
    COUNTS["simulate (batch)"] += 1
    p = [fj.JointParams.paper()] * 2
    c, r = [fj.FiniteTimeNTSMC(sample_time=0.0)] * 2, [fj.HOTP(0.0, 1.0)] * 2
    kw = {"t_span": (0.0, 0.1), "dt": 0.01, "solver": "rk4-compiled"}
    case = data.draw(st.sampled_from(["solver", "on_failure", "dt", "t_span", "params",
                                      "controller", "reference", "x0", "both_ic",
                                      "max_abs_state", "save_every", "n_threads", "lengths"]))
    if case == "solver":
        kw["solver"] = data.draw(st.one_of(st.text(max_size=8).filter(
            lambda v: v not in available_backends() and v not in ("auto", "auto-fixed")),
            st.none(),
            st.integers()))
    elif case == "on_failure":
        kw["on_failure"] = data.draw(st.text(max_size=5).filter(
            lambda v: v not in ("raise", "flag")))      # "flag" is 4 characters: valid
    elif case == "dt":
        kw["dt"] = data.draw(non_positive().filter(lambda v: v is not None))  # None: default
    elif case == "t_span":
        a = data.draw(reals(-5.0, 5.0))
        kw["t_span"] = data.draw(st.one_of(st.just((a, a)), st.just((a + 1.0, a)),
                                           st.just((0.0, math.nan)), st.just("ab")))
    elif case == "params":
        p = data.draw(st.one_of(WRONG_TYPE, st.just([])))
    elif case == "controller":
        c = data.draw(st.one_of(WRONG_TYPE, st.just([])))
    elif case == "reference":
        r = data.draw(st.one_of(WRONG_TYPE, st.just([])))
    elif case == "x0":
        kw["x0"] = data.draw(st.one_of(st.just([0.0, math.nan, 0.0, 0.0]), st.just([0.0] * 3),
                                       st.just(np.zeros((2, 2, 4))), st.just(np.zeros((3, 4))),
                                       st.just("x")))
    elif case == "both_ic":
        kw["x0"], kw["initial_condition"] = [0.0] * 4, "on_reference"
    elif case == "max_abs_state":
        kw["max_abs_state"] = data.draw(non_positive().filter(lambda v: v is not None))
    elif case == "save_every":
        kw["save_every"] = data.draw(st.one_of(st.integers(-10, 0), st.text(max_size=2)))
    elif case == "n_threads":
        kw["options"] = {"n_threads": data.draw(st.one_of(st.integers(-10, 0),
                                                           st.text(min_size=1, max_size=2)))}
    else:  # batch lengths that do not broadcast
        p = [fj.JointParams.paper()] * 2
        c = [fj.FiniteTimeNTSMC()] * 3
    assert_rejects(fj.simulate, p, c, r, **kw)


def test_zz_counts():
    print("\nfuzzed inputs per entry point (batch):")
    for name, n in sorted(COUNTS.items()):
        print(f"  {name}: {n}")
    if len(COUNTS) < 2:
        pytest.skip("fuzz tests were deselected")
    for name, n in COUNTS.items():
        assert n >= 1000, f"{name} took only {n} fuzzed inputs"
