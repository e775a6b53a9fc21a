"""The default single-run fast path (issue 13): accuracy, lazy derived histories, caches.

``simulate(P, FixedTimeNTSMC(...), HOTP(...), (0, 5))`` with no solver argument runs the
adaptive compiled kernel without evaluating the law at the output times; ``u``/``tau``/``s``
are computed on first access (:func:`flexjoint._compiled.closed_loop.aux_eval`), the errors
and the reference from the plan. These tests pin that the lazy values are the kernel's own
(bit for bit) and the numpy law's (to rounding), that the default call is accurate against an
independent tight solver, and that the caches of the hot path never hand out stale data.
"""

from __future__ import annotations

import math
import pickle
import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flexjoint import HOTP, Disturbance, FixedTimeNTSMC, JointParams, SimulationResult, simulate
from flexjoint.simulation.driver import _law_part
from flexjoint.testing import continuous, plain_closed_loop

# These tests check the continuous-time loop and its integrators: the controllers are the
# continuous idealisation (sample_time=0). The sampled default (2 kHz, zero-order hold) is
# tested in tests/test_simulate_sampling.py.
FixedTimeNTSMC = continuous(FixedTimeNTSMC)


P = JointParams.paper()
REF = HOTP(4.2146e-3, 2.928, math.radians(15.0), math.radians(45.0))
with warnings.catch_warnings():
    warnings.simplefilter("ignore")           # xi = 0.55: DoubtfulSettingWarning
    CTRL = FixedTimeNTSMC(alpha=0.6, xi=0.55, T_e=0.3, T_s=1.0, alpha_s=0.1)


def _plain_rhs(p: JointParams, ref: HOTP, ctrl: FixedTimeNTSMC):
    """Independent plain-Python closed loop (math module; no code shared with the library's
    numpy or compiled paths)."""
    return plain_closed_loop(p, ctrl, ref)


@pytest.fixture(scope="module")
def default_run():
    return simulate(P, CTRL, REF, (0.0, 5.0))


def test_default_call_is_accurate_against_tight_dop853(default_run):
    """e1 of the default call within 1e-8 rad of scipy DOP853 at rtol 1e-12 (restarted at
    the jerk jump t_f), on every saved point; the recorded choice is the adaptive kernel."""
    r = default_run
    md = r.metadata
    assert md["integrator"] == "dop853-compiled" and md["method_requested"] == "auto"
    assert md["rtol"] == 5e-8 and md["atol"] == 5e-10 and md["dt_s"] == pytest.approx(1e-3)
    assert md["error_norm"] == "rms5" and md["solver_options"]["error_norm"] == "rms5"
    assert r.t.size == 5001 and r.t[-1] == 5.0
    rhs, reference = _plain_rhs(P, REF, CTRL)
    grid = r.t[::5]
    a = solve_ivp(rhs, (0.0, REF.t_f), np.zeros(4), method="DOP853", rtol=1e-12, atol=1e-14,
                  dense_output=True)
    b = solve_ivp(rhs, (REF.t_f, 5.0), a.y[:, -1], method="DOP853", rtol=1e-12, atol=1e-14,
                  dense_output=True)
    theta = np.where(grid <= REF.t_f, a.sol(np.minimum(grid, REF.t_f))[2],
                     b.sol(np.maximum(grid, REF.t_f))[2])
    e1_ref = np.array([reference(t)[0] for t in grid]) - theta
    err = np.abs(r.e1[::5] - e1_ref).max()
    assert err <= 1e-8, f"default call e1 off the tight reference by {err:.3g} rad"
    # and it is not trivially so: the error signal itself is large at the start
    assert abs(r.e1[0]) > 0.2


def test_lazy_aux_equals_the_kernels_eager_aux_bit_for_bit():
    """The lazily computed (tau, s) are exactly the values the kernel writes when asked to
    evaluate the law at the output times itself (the pre-issue-13 behaviour)."""
    from flexjoint._compiled import closed_loop as K
    from flexjoint.simulation.backends.compiled import pack_runs

    r = simulate(P, CTRL, REF, (0.0, 5.0))
    assert not r.is_materialized                      # the fast path really is lazy
    pk = pack_runs((P,), (P,), (REF,), (CTRL,), (Disturbance.none(),), np.zeros((1, 4)),
                   0.0, 5.0, False)
    oy = np.full((r.t.size, 5), np.nan)
    oa = np.full((r.t.size, 4), np.nan)
    st = K.dop853_integrate(pk.plants[0], pk.refcs[0], pk.refss[0], pk.gains[0], pk.dists[0],
                            pk.step_times[0], pk.y0[0], 0.0, 5.0, r.t,
                            pk.breaks[0, : pk.n_breaks[0]], 5e-8, 5e-10, 0.0, math.inf,
                            50_000, 1e6, oy, oa, K.DOP853_NORM_RMS5)
    assert st[0] == 0
    np.testing.assert_array_equal(r.x, oy[:, :4])    # same states (aux or not)
    np.testing.assert_array_equal(r.tau, oa[:, 0])
    np.testing.assert_array_equal(r.s, oa[:, 1])
    np.testing.assert_array_equal(r.u, -oa[:, 0] / P.J_m)
    # e1/e2 from the plan (numpy) agree with the kernel's to rounding
    np.testing.assert_allclose(r.e1, oa[:, 2], rtol=0, atol=1e-14)
    np.testing.assert_allclose(r.e2, oa[:, 3], rtol=0, atol=1e-12)
    assert r.is_materialized


def test_lazy_aux_equals_the_numpy_law_at_the_saved_states(default_run):
    """u, tau, s of the fast path against the numpy controller law at the same states."""
    from flexjoint.simulation.problem import SolverOptions, build_problem

    r = default_run
    prob = build_problem(P, CTRL, REF, (0.0, 5.0), options=SolverOptions.from_mapping(
        None, dt=1e-3))
    cmd = prob.reference(r.t)
    law = _law_part(prob, r.t, r.x, r.z, cmd, None, np.zeros((), bool))
    for k in ("u", "tau", "s"):
        np.testing.assert_allclose(getattr(r, k), law[k], rtol=1e-10, atol=1e-9, err_msg=k)
    np.testing.assert_allclose(r.signals["s"], law["s"], rtol=1e-10, atol=1e-9)


def test_lazy_groups_are_independent_and_values_do_not_depend_on_access_order():
    r1 = simulate(P, CTRL, REF, (0.0, 5.0))
    r2 = simulate(P, CTRL, REF, (0.0, 5.0))
    e1_first = r1.e1.copy()                            # errors first (no law evaluated)
    assert not r1.is_materialized
    u_first = r2.u.copy()                              # law first
    np.testing.assert_array_equal(e1_first, r2.e1)
    np.testing.assert_array_equal(u_first, r1.u)
    for k in ("tau", "s", "e2", "E", "reference", "disturbance"):
        np.testing.assert_array_equal(getattr(r1, k), getattr(r2, k), err_msg=k)
    assert r1.reference.shape == (3, r1.t.size) and r1.disturbance.shape == r1.t.shape
    np.testing.assert_array_equal(r1.E, r1.x[:, 0] - r1.x[:, 2])


def test_result_is_immutable_picklable_and_roundtrips(tmp_path):
    r = simulate(P, CTRL, REF, (0.0, 5.0))
    with pytest.raises(AttributeError, match="immutable"):
        r.u = np.zeros(3)
    with pytest.raises(AttributeError, match="immutable"):
        r.t = np.zeros(3)
    back = pickle.loads(pickle.dumps(r))              # materialises; no closure pickled
    assert back.is_materialized
    np.testing.assert_array_equal(back.tau, r.tau)
    r.save(tmp_path / "r.npz")
    loaded = SimulationResult.load(tmp_path / "r.npz")
    for k in ("t", "x", "u", "tau", "s", "e1", "e2", "E", "reference", "disturbance"):
        np.testing.assert_array_equal(getattr(loaded, k), getattr(r, k), err_msg=k)
    assert loaded.metadata["integrator"] == "dop853-compiled"
    assert "SimulationResult(" in repr(r) and "dop853-compiled" in repr(r)


def test_missing_arrays_without_lazy_are_refused():
    with pytest.raises(ValueError, match="needs u"):
        SimulationResult(t=np.zeros(2), x=np.zeros((2, 4)), z=np.zeros((2, 0)), metadata={})


def test_caches_never_hand_out_another_objects_data():
    """Same objects twice: identical results; another plant, plan, controller or x0: the
    packed arrays and the recorded metadata follow the new objects."""
    a = simulate(P, CTRL, REF, (0.0, 5.0))
    b = simulate(P, CTRL, REF, (0.0, 5.0))
    np.testing.assert_array_equal(a.x, b.x)
    P2 = JointParams(K=100.0, J_m=10.0, J_l=8.0, Mgl=10.0)
    c = simulate(P2, CTRL, REF, (0.0, 5.0))
    assert c.metadata["params"]["K"] == 100.0 and a.metadata["params"]["K"] == 120.0
    assert np.abs(c.x[:, 0] - a.x[:, 0]).max() > 1e-6
    ref2 = HOTP(4.2146e-3, 2.928, math.radians(10.0), math.radians(45.0))
    d = simulate(P, CTRL, ref2, (0.0, 5.0))
    assert d.e1[0] == pytest.approx(math.radians(10.0)) and a.e1[0] == pytest.approx(
        math.radians(15.0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ctrl2 = FixedTimeNTSMC(alpha=0.6, xi=0.55, T_e=0.3, T_s=2.0, alpha_s=0.1)
    e = simulate(P, ctrl2, REF, (0.0, 5.0))
    assert e.metadata["controller"]["T_s"] == 2.0
    assert np.abs(e.e1 - a.e1).max() > 1e-4
    x0 = np.array([0.1, 0.0, 0.1, 0.0])
    f = simulate(P, CTRL, REF, (0.0, 5.0), x0=x0)
    np.testing.assert_array_equal(f.x[0], x0)
    np.testing.assert_array_equal(a.x[0], np.zeros(4))
    # a mutated metadata dict does not leak into the next result
    a.metadata["params"]["K"] = -1.0
    assert simulate(P, CTRL, REF, (0.0, 5.0)).metadata["params"]["K"] == 120.0


def test_flagged_failure_keeps_nan_rows_in_the_lazy_arrays():
    """A run stopped by the step budget (on_failure='flag'): the states are NaN from the
    failure on and so are the lazily computed u/tau/s (no error raised for them)."""
    # (named: solver="auto" would re-run it with the fixed step and say so, see
    # tests/test_simulate_divergence.py)
    r = simulate(P, CTRL, REF, (0.0, 5.0), on_failure="flag", options={"max_steps": 100},
                 solver="dop853-compiled", dt=1e-3)
    assert not r.success and r.metadata["integrator"] == "dop853-compiled"
    assert r.fallback is None
    bad = np.isnan(r.x[:, 0])
    assert bad.any() and np.isnan(r.u[bad]).all() and np.isfinite(r.u[~bad]).all()


def test_auto_is_the_rms5_dop853_and_reproducible_by_name():
    """The auto choice is an ordinary named call: the same arrays with solver="dop853-compiled"
    and the recorded options; the "hairer" norm (scipy's) stays the explicit default."""
    a = simulate(P, CTRL, REF, (0.0, 5.0))
    md = a.metadata
    b = simulate(P, CTRL, REF, (0.0, 5.0), solver=md["integrator"], rtol=md["rtol"],
                 atol=md["atol"], dt=md["dt_s"],
                 options={"error_norm": md["error_norm"],
                          "max_steps": md["solver_options"]["max_steps"]})
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.u, b.u)
    c = simulate(P, CTRL, REF, (0.0, 5.0), solver="dop853-compiled", rtol=5e-8, atol=5e-10,
                 dt=1e-3)
    assert c.metadata["error_norm"] == "hairer"
    assert c.metadata["integrator_stats"]["n_rhs_evaluations"] != \
        md["integrator_stats"]["n_rhs_evaluations"]
    with pytest.raises(ValueError, match="error_norm must be one of"):
        simulate(P, CTRL, REF, (0.0, 1.0), options={"error_norm": "max"})


def test_rms5_batch_equals_the_runs_done_alone():
    """A batch on the auto path runs the rms5 batch kernel: each member equals its run."""
    refs = [REF, HOTP(4.2146e-3, 2.0, math.radians(5.0), math.radians(40.0))]
    batch = simulate(P, CTRL, refs, (0.0, 3.0))
    assert batch.metadata["integrator"] == "dop853-compiled"
    assert batch.metadata["error_norm"] == "rms5"
    for i, ref in enumerate(refs):
        one = simulate(P, CTRL, ref, (0.0, 3.0))
        np.testing.assert_array_equal(batch.x[:, i], one.x)
        np.testing.assert_array_equal(batch.tau[:, i], one.tau)


@pytest.mark.parametrize("solver", ["auto", "dopri-compiled", "dop853-compiled"])
def test_last_output_row_when_n_dt_rounds_past_the_end(solver):
    """t0 + n·dt can round one ulp past t1 (here 3·(span/3) > span): the adaptive solvers stop
    at t1 and once left that last row unwritten (NaN -> a false 'u not finite' error). The
    last row must be the state at t1 (compared with scipy's DOP853, tight)."""
    import flexjoint as fj

    span = 0.12427849509334198
    assert 3 * (span / 3) > span           # the rounding this test is about
    p = fj.JointParams.paper()
    ctrl = FixedTimeNTSMC(alpha=0.5, xi=0.25, T_e=1.0, T_s=2.0, alpha_s=0.5)
    ref = fj.HOTP(0.0, 1.0, 0.1, 0.3)
    res = fj.simulate(p, ctrl, ref, t_span=(0.0, span), dt=span / 3, solver=solver)
    assert np.all(np.isfinite(res.x)) and np.all(np.isfinite(res.u))
    tight = fj.simulate(p, ctrl, ref, t_span=(0.0, span), solver="scipy", rtol=1e-12,
                        atol=1e-14)
    assert abs(res.t[-1] - span) <= 1e-15
    np.testing.assert_allclose(res.x[-1], tight.x[-1], rtol=0, atol=1e-7)



def test_arm_last_output_row_when_n_dt_rounds_past_the_end():
    import flexjoint as fj

    GAINS = FixedTimeNTSMC(alpha=0.5, xi=0.25, T_e=1.0, T_s=2.0, alpha_s=0.5)
    from flexjoint.models.arm import ElasticJointArm
    from flexjoint.trajectories.joint_space import joint_plan

    arm = ElasticJointArm.from_robot("planar2")
    plan = joint_plan("quintic", [0.0, 0.0], [0.2, -0.1], 1.0)
    span = 0.12427849509334198
    res = fj.simulate(arm, GAINS, plan, t_span=(0.0, span), dt=span / 3,
                      feedforward="static", x0=arm.rest_state([0.0, 0.0]))
    assert res.metadata["integrator"].startswith("arm-compiled")
    assert np.all(np.isfinite(res.x)) and np.abs(res.x[-1]).max() > 0.0
    rk4 = fj.simulate(arm, GAINS, plan, t_span=(0.0, span), dt=1e-4,
                      feedforward="static", x0=arm.rest_state([0.0, 0.0]),
                      solver="arm-compiled-rk4")
    np.testing.assert_allclose(res.x[-1], rk4.x[-1], rtol=0, atol=1e-7)
