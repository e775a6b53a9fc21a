"""Batches through the one door, :func:`flexjoint.simulate` with sequences: batch run i == the
same run alone (and independent references: scipy, the numpy RK4); seeded sampling."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from flexjoint.analysis import metrics
from flexjoint.control.finite_time import FiniteTimeNTSMC
from flexjoint.control.fixed_time import FixedTimeNTSMC
from flexjoint.errors import InvalidParameterError
from flexjoint.models.disturbance import Disturbance
from flexjoint.models.params import JointParams
from flexjoint.models.plant import dynamics
from flexjoint.simulation import simulate
from flexjoint.studies.sampling import sample_parameters
from flexjoint.testing import continuous
from flexjoint.trajectories import HOTP

# These tests check the continuous-time loop and its integrators: the controllers are the
# continuous idealisation (sample_time=0). The sampled default (2 kHz, zero-order hold) is
# tested in tests/test_simulate_sampling.py.
FixedTimeNTSMC = continuous(FixedTimeNTSMC)
FiniteTimeNTSMC = continuous(FiniteTimeNTSMC)


P = JointParams.paper()
REF = HOTP(4.2146e-3, 2.928, math.radians(15.0), math.radians(45.0))
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    FIXED = FixedTimeNTSMC()


def _x0(sample):
    """The plant of each run at rest with e1(0) = sample.e1_0 (eta = theta = plan start - e1_0)."""
    th = REF.start - np.asarray(sample.e1_0, float)
    x0 = np.zeros((th.size, 4))
    x0[:, 0] = th
    x0[:, 2] = th
    return x0


def test_sampling_is_seeded_and_in_range():
    a = sample_parameters(200, rng=7)
    b = sample_parameters(200, rng=7)
    c = sample_parameters(200, rng=8)
    for k in ("K", "J_m", "J_l", "Mgl", "e1_0_rad"):
        np.testing.assert_array_equal(a.arrays()[k], b.arrays()[k])
        assert not np.array_equal(a.arrays()[k], c.arrays()[k])
    assert a.seed == 7 and a.to_dict()["seed"] == 7
    arr = a.arrays()
    for k in ("K", "J_m", "J_l", "Mgl"):
        rel = arr[k] / getattr(P, k)
        assert rel.min() >= 0.8 and rel.max() <= 1.2
        assert rel.max() - rel.min() > 0.3          # really spread over ±20 %
    assert arr["e1_0_rad"].min() >= 0.0 and arr["e1_0_rad"].max() <= math.radians(15.0)
    # a Generator is used as given (seed not known -> None); a fresh seed is recorded
    g = sample_parameters(3, rng=np.random.default_rng(7))
    np.testing.assert_array_equal(g.arrays()["K"], sample_parameters(3, rng=7).arrays()["K"])
    assert g.seed is None
    assert isinstance(sample_parameters(2).seed, int)


def test_sampling_validation():
    with pytest.raises(InvalidParameterError, match="spread"):
        sample_parameters(3, spread=1.5, rng=0)
    with pytest.raises(InvalidParameterError, match="e1_0_range"):
        sample_parameters(3, e1_0_range=(1.0, 0.0), rng=0)
    with pytest.raises(InvalidParameterError, match="rng"):
        sample_parameters(3, rng="seed")
    from flexjoint.errors import InvalidTypeError

    for bad in ("ab", ("x", "x")):                     # text: a documented error, not float()'s
        with pytest.raises(InvalidTypeError, match="e1_0_range"):
            sample_parameters(3, e1_0_range=bad, rng=0)


@pytest.mark.slow
@pytest.mark.parametrize("method", ["dopri-compiled", "dop853-compiled"])
def test_dopri_batch_run_equals_single_run(method):
    sample = sample_parameters(6, rng=3)
    x0 = _x0(sample)
    res = simulate(list(sample.params), FIXED, REF, model=P, x0=x0, dt=1e-2, solver=method,
                   options={"n_threads": 2})
    assert res.batch_shape == (6,) and res.e1.shape == (res.t.size, 6)
    assert np.all(res.status == 0)
    for i in range(6):
        one = simulate(sample.params[i], FIXED, REF, model=P, x0=x0[i], dt=1e-2, solver=method)
        for name in ("x", "e1", "e2", "s", "tau", "E"):
            np.testing.assert_allclose(getattr(res, name)[:, i], getattr(one, name),
                                       rtol=0, atol=1e-10)


@pytest.mark.slow
def test_batch_of_one_equals_scipy_and_its_member_has_the_metrics():
    """A batch of one (default x0: at rest at 0 rad) against a tight scipy run."""
    res = simulate([P], FIXED, [REF], dt=1e-2, solver="dopri-compiled")
    assert res.batch_shape == (1,)
    tight = simulate(P, FIXED, REF, dt=1e-2, solver="scipy", rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(res.e1[:, 0], tight.e1, rtol=0, atol=1e-8)
    # result[i] is a SimulationResult usable with the metrics
    one = res[0]
    np.testing.assert_allclose(one.e1, tight.e1, rtol=0, atol=1e-8)
    m = metrics.tracking_metrics(one, REF.t_f)
    assert m is not None


@pytest.mark.slow
def test_rk4_batch_finite_time_equals_single_and_numpy():
    sample = sample_parameters(4, rng=11)
    ctrl = FiniteTimeNTSMC()
    x0 = _x0(sample)
    kw = dict(model=P, solver="rk4-compiled", dt=2e-3, save_every=5, t_span=(0.0, 3.0))
    res = simulate(list(sample.params), ctrl, REF, x0=x0, **kw)
    assert res.z.shape == (res.t.size, 4, 1)
    for i in range(4):
        one = simulate(sample.params[i], ctrl, REF, x0=x0[i], **kw)
        np.testing.assert_allclose(res.x[:, i], one.x, rtol=0, atol=1e-10)
        np.testing.assert_allclose(res.z[:, i], one.z, rtol=0, atol=1e-10)
    # and run 0 equals the numpy RK4 backend started from the same state
    ref_np = simulate(sample.params[0], ctrl, REF, x0=x0[0], **{**kw, "solver": "rk4"})
    np.testing.assert_allclose(res.x[:, 0], ref_np.x, rtol=0, atol=1e-10)


@pytest.mark.slow
def test_model_mismatch_and_disturbance_against_scipy():
    """Controller on the nominal model, plant perturbed, per-run disturbances: compare with
    solve_ivp on an RHS built from the numpy controller and plant.dynamics."""
    from scipy.integrate import solve_ivp

    plants = [JointParams(K=100.0, J_m=11.5, J_l=7.0, Mgl=11.0),
              JointParams(K=140.0, J_m=9.0, J_l=9.0, Mgl=8.5)]
    dists = [Disturbance.step(2.0, 1.3), Disturbance(sin_amplitudes=[1.0],
                                                     sin_frequencies=[6.0])]
    t_eval = np.linspace(0.0, 4.0, 81)
    res = simulate(plants, FIXED, REF, model=P, disturbance=dists, t_span=(0.0, 4.0),
                   dt=0.05, solver="dopri-compiled", rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(res.t, t_eval, rtol=0, atol=1e-12)
    for i, (pl, d) in enumerate(zip(plants, dists, strict=True)):
        def rhs(t, x, pl=pl, d=d):
            r = REF.evaluate(np.array(t), order=2)
            u = float(FIXED.evaluate_state(t, x, r, None, model=P).u)
            return dynamics(t, x, -P.J_m * u, pl, float(d(t)))

        segs = [(0.0, 1.3), (1.3, REF.t_f), (REF.t_f, 4.0)]
        x = np.zeros(4)
        ys = []
        for a, b in segs:
            te = t_eval[(t_eval >= a) & (t_eval < b)] if b < 4.0 else t_eval[t_eval >= a]
            sol = solve_ivp(rhs, (a, b), x, method="DOP853", rtol=1e-12, atol=1e-14,
                            t_eval=te, dense_output=True)
            ys.append(sol.y.T)
            x = sol.sol(b)
        ref_x = np.concatenate(ys)
        np.testing.assert_allclose(res.x[:, i], ref_x, rtol=0, atol=2e-8)


def test_flag_mode_keeps_going_and_marks_failures():
    res = simulate([P, P.replace(K=60.0)], FIXED, REF, model=P, dt=1e-2, max_abs_state=0.8,
                   solver="dopri-compiled", on_failure="flag")
    bad = res.status != 0
    assert bad.any() and not res.success
    assert np.isnan(res.e1[-1, bad]).all()
    assert np.isfinite(res.e1[:, ~bad]).all()


def test_batch_validation():
    """simulate's batch axis: lengths that do not broadcast, one controller type per batch."""
    with pytest.raises(InvalidParameterError, match="batch sizes disagree"):
        simulate([P, P, P], FIXED, [REF, REF], dt=1e-2)
    with pytest.raises(InvalidParameterError, match="one controller type"):
        simulate(P, [FIXED, FiniteTimeNTSMC()], REF, solver="rk4-compiled", dt=1e-2)
    with pytest.raises(InvalidParameterError, match="x0"):
        simulate([P, P], FIXED, REF, x0=np.zeros((3, 4)), dt=1e-2)


@pytest.mark.slow
def test_gravity_compensation_and_explicit_x0_match_numpy_simulate():
    x0 = np.array([0.05, 0.0, 0.1, 0.2])
    kw = dict(t_span=(0.0, 3.0), dt=2e-3, x0=x0, feedforward="static")
    for ctrl in (FIXED, FiniteTimeNTSMC()):
        ref_np = simulate(P, ctrl, REF, solver="rk4", **kw)
        res = simulate([P, P], ctrl, REF, solver="rk4-compiled", **kw)
        for i in range(2):
            np.testing.assert_allclose(res.x[:, i], ref_np.x, rtol=0, atol=1e-10)
            np.testing.assert_allclose(res.e1[:, i], ref_np.e1, rtol=0, atol=1e-10)
            np.testing.assert_allclose(res.tau[:, i], ref_np.tau, rtol=0, atol=1e-7)
            np.testing.assert_allclose(res.s[:, i], ref_np.s, rtol=0, atol=1e-9)


@pytest.mark.slow
def test_span_starting_before_the_plan_steps_onto_t0_and_tf():
    """t_span = (-0.5, 4): the plan starts at t = 0 (a break point) and ends at t_f."""
    kw = dict(t_span=(-0.5, 4.0), dt=1e-2, x0=np.zeros(4))
    tight = simulate(P, FIXED, REF, solver="scipy", rtol=1e-12, atol=1e-14, **kw)
    res = simulate([P, P], FIXED, REF, solver="dopri-compiled", rtol=1e-10, atol=1e-12, **kw)
    np.testing.assert_allclose(res.t, tight.t, rtol=0, atol=1e-12)
    for i in range(2):
        np.testing.assert_allclose(res.e1[:, i], tight.e1, rtol=0, atol=1e-8)


def test_mixed_references_in_one_batch_equal_single_runs():
    from flexjoint.trajectories import Cubic, quintic

    refs = [REF, Cubic(3.0, 0.0, 0.5), quintic(2.0, 0.1, 0.3)]
    res = simulate(P, FIXED, refs, dt=1e-2, solver="dop853-compiled")
    for i, r in enumerate(refs):
        one = simulate(P, FIXED, r, dt=1e-2, solver="dop853-compiled")
        np.testing.assert_allclose(res.x[:, i], one.x, rtol=0, atol=1e-10)
        np.testing.assert_allclose(res.e1[:, i], one.e1, rtol=0, atol=1e-10)


def test_simulate_batch_is_gone():
    """One door: the second batch route and its result type are not exported any more."""
    import flexjoint as fj

    for name in ("simulate_batch", "BatchResult", "ParameterSample"):
        with pytest.raises(AttributeError):
            getattr(fj, name)
        assert name not in fj.__all__
    with pytest.raises(ImportError):
        __import__("flexjoint.simulation.batch")
