"""simulate(..., reduce=...): the one definition of the per-run metrics (simulation/reduce.py).

reduce_result is checked against a hand computation (plain Python loops over the samples,
sharing no code with it) on synthetic histories, for one run, a batch and a 2-joint arm; the
reduced result of simulate against reduce_result of the same run with full histories; bad
reduce= values against their one-line errors.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexjoint import HOTP, Disturbance, FiniteTimeNTSMC, FixedTimeNTSMC, JointParams, simulate
from flexjoint.errors import (
    InvalidParameterError,
    SimulationDivergedError,
    UnknownKeywordError,
)
from flexjoint.simulation.reduce import METRICS, Reduce, as_reduce, reduce_result
from flexjoint.simulation.result import HistoriesNotKeptError, SimulationResult, Status
from flexjoint.testing import continuous

P = JointParams.paper()
#: the laws (continuous; xi = 0.35 inside the proof's (0, 1/e): no doubtful-setting warning)
LAWS = {"fixed-time": lambda: continuous(FixedTimeNTSMC)(xi=0.35),
        "finite-time": continuous(FiniteTimeNTSMC)}
REF = HOTP(4.2146e-3, 0.6, math.radians(5.0), math.radians(45.0))


# ------------------------------------------------------------------ hand computation
def _hand(t, E, e1, tau, t_f, tol):
    """The metrics of one joint of one run, sample by sample (METRICS.md)."""
    N = len(t)
    win = [E[j] for j in range(N) if t[j] >= t_f]
    residual = (max(win) - min(win)) / 2 if win else math.nan
    last = -1
    for j in range(N):
        if abs(e1[j]) >= tol:
            last = j
    conv = t[0] if last < 0 else (t[last + 1] if last + 1 < N else math.nan)
    peak = max(abs(v) for v in tau)
    emax = max(abs(v) for v in e1)
    iae = sum((abs(e1[j]) + abs(e1[j + 1])) / 2 * (t[j + 1] - t[j]) for j in range(N - 1))
    d = [(tau[k] - tau[k - 1]) ** 2 for k in range(1, N) if t[k - 1] >= t_f]
    chat = math.sqrt(sum(d) / len(d)) if d else math.nan
    return {"residual_rad": residual, "convergence_time_s": conv, "peak_torque_Nm": peak,
            "max_error_rad": emax, "iae_rad_s": iae, "chattering_Nm": chat}


def _synthetic(batch=(), n=1, N=41, seed=1, t_f=1.0, status=None):
    """A SimulationResult with random histories on t = 0, 0.05, ..., 2 s."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 2.0, N)
    shape = (N, *batch, n)
    x = np.zeros((N, *batch, 4 * n))
    x[..., :n] = rng.normal(size=shape)
    x[..., 2 * n:3 * n] = rng.normal(size=shape)
    # e1 decays with noise: it crosses tol somewhere inside
    e1 = np.exp(-3 * t).reshape((N,) + (1,) * (len(shape) - 1)) * rng.uniform(
        0.5, 1.5, size=shape) * 0.02
    tau = rng.normal(size=shape) * 10
    E = x[..., :n] - x[..., 2 * n:3 * n]
    sq = (lambda a: a[..., 0]) if n == 1 else (lambda a: a)
    md = {"reference": {"t_f_s": t_f}}
    st = np.zeros(batch, dtype=np.int64) if status is None else status
    r = SimulationResult(t=t, x=x, z=np.zeros((N, *batch, 0)), u=sq(tau), tau=sq(tau),
                         s=sq(tau), e1=sq(e1), e2=sq(e1), E=sq(E),
                         reference=np.zeros((3, N, *batch) + (() if n == 1 else (n,))),
                         disturbance=np.zeros(N), metadata=md, status=st, n_joints=n)
    return r, t, E, e1, tau


def test_reduce_result_equals_the_hand_computation_for_one_run():
    r, t, E, e1, tau = _synthetic()
    got = reduce_result(r, Reduce(tol=2e-3))
    want = _hand(t, E[:, 0], e1[:, 0], tau[:, 0], 1.0, 2e-3)
    assert set(got) == set(METRICS)
    for k in METRICS:
        assert got[k].shape == ()
        np.testing.assert_allclose(got[k], want[k], rtol=1e-13, atol=0, err_msg=k)
    assert 0.0 < float(got["convergence_time_s"]) < 2.0        # a crossing inside the record


def test_reduce_result_batch_and_arm_take_the_max_over_joints_and_sum_iae():
    r, t, E, e1, tau = _synthetic(batch=(3,), n=2, seed=4)
    got = reduce_result(r, Reduce(tol=2e-3))
    for b in range(3):
        per = [_hand(t, E[:, b, j], e1[:, b, j], tau[:, b, j], 1.0, 2e-3) for j in range(2)]
        for k in METRICS:
            want = (sum(p[k] for p in per) if k == "iae_rad_s" else max(p[k] for p in per))
            np.testing.assert_allclose(got[k][b], want, rtol=1e-13, err_msg=k)


def test_reduce_result_windows_tolerance_and_failed_runs():
    st = np.array([0, int(Status.DIVERGED)])
    r, t, E, e1, tau = _synthetic(batch=(2,), status=st)
    # t_f past the record: no window, nan residual and chattering
    got = reduce_result(r, Reduce(t_f=5.0, tol=1e-12))
    assert np.isnan(got["residual_rad"][0]) and np.isnan(got["chattering_Nm"][0])
    # tol below every |e1|: the last point is above, never settles -> nan
    assert np.isnan(got["convergence_time_s"][0])
    # tol above every |e1|: settled from t0
    got = reduce_result(r, Reduce(tol=1.0))
    assert got["convergence_time_s"][0] == t[0]
    # the failed run is nan everywhere
    assert all(np.isnan(v[1]) for v in got.values())
    # metric subset, in the order asked
    got = reduce_result(r, ["iae_rad_s", "peak_torque_Nm"])
    assert list(got) == ["iae_rad_s", "peak_torque_Nm"]


def test_bad_reduce_values_raise_one_line_value_errors():
    with pytest.raises(ValueError, match=r"'resid'.*valid metrics: residual_rad, "
                                         r"convergence_time_s"):
        as_reduce(["resid"])
    with pytest.raises(ValueError, match="unknown metric 'bogus'"):
        simulate(P, LAWS["fixed-time"](), REF, t_span=(0.0, 0.7), reduce=("bogus",))
    for bad in (3, [], {}, 2.5):
        with pytest.raises(InvalidParameterError, match="reduce="):
            as_reduce(bad)
    with pytest.raises(InvalidParameterError, match="tol"):
        Reduce(tol=0.0)
    with pytest.raises(InvalidParameterError, match="t_f"):
        Reduce(t_f=math.nan)
    assert as_reduce(None) is None and as_reduce(False) is None
    assert as_reduce(True).metrics == METRICS and as_reduce("iae_rad_s").metrics == (
        "iae_rad_s",)


@pytest.mark.parametrize("law", ["fixed-time", "finite-time"])
@pytest.mark.parametrize("sampled", [False, True])
def test_simulate_reduce_equals_reduce_result_of_the_full_run(law, sampled):
    """The generic path (a backend without its own reduction: the numpy RK4)."""
    ctrl = LAWS[law]()
    if sampled:
        ctrl = ctrl.with_sample_time(5e-3)
    solver = "rk4-zoh" if sampled else "rk4"
    plants = [P, P.replace(K=100.0), P.replace(J_m=9.0)]
    kw = dict(model=P, t_span=(0.0, 0.8), dt=1e-3, solver=solver, on_failure="flag")
    full = simulate(plants, ctrl, REF, **kw)
    red = simulate(plants, ctrl, REF, reduce=True, **kw)
    want = reduce_result(full)
    assert red.reduced and not full.reduced and red.batch_shape == (3,)
    for k in METRICS:
        np.testing.assert_array_equal(red.metrics[k], want[k])
    assert red.metrics["peak_torque_Nm"].shape == (3,)
    assert red.metadata["reduce"]["metrics"] == list(METRICS)
    np.testing.assert_array_equal(red.status, full.status)
    assert not red.diverged.any() and not red.fallback_runs.any()
    one = red[1]
    assert isinstance(one.metrics["iae_rad_s"], float)
    assert one.metrics["iae_rad_s"] == want["iae_rad_s"][1]


def test_a_reduced_result_keeps_no_histories():
    r = simulate(P, LAWS["fixed-time"](), REF, t_span=(0.0, 0.7), dt=1e-3, solver="rk4",
                 reduce=["residual_rad"])
    assert isinstance(r.metrics["residual_rad"], float) and r.success
    for name in ("t", "x", "e1", "tau", "E", "u"):
        with pytest.raises(HistoriesNotKeptError, match=r"reduce=None.*keep the histories"):
            getattr(r, name)
    assert "reduced" in repr(r) and r.to_dict()["metrics"]["residual_rad"] == pytest.approx(
        r.metrics["residual_rad"])
    with pytest.raises(InvalidParameterError, match="metrics exists for reduced runs"):
        _ = simulate(P, LAWS["fixed-time"](), REF, t_span=(0.0, 0.7), dt=1e-3,
                     solver="rk4").metrics


def test_a_diverging_reduced_run_is_flagged_diverged_with_nan_metrics():
    # a 10 kN·m step on the motor: the deflection leaves the envelope (|q − θ| > π rad)
    ctrl = LAWS["fixed-time"]()
    dists = [Disturbance.none(), Disturbance(step_amplitude=1e4, step_time=0.3)]
    kw = dict(model=P, t_span=(0.0, 1.0), dt=1e-3, solver="rk4", disturbance=dists)
    r = simulate(P, [ctrl, ctrl], REF, reduce=True, on_failure="flag", **kw)
    assert r.diverged.tolist() == [False, True] and not r.success
    assert all(np.isfinite(v[0]) and np.isnan(v[1]) for v in r.metrics.values())
    with pytest.raises(SimulationDivergedError):
        simulate(P, [ctrl, ctrl], REF, reduce=True, **kw)


def test_removed_spellings_are_unknown_keywords_with_a_suggestion():
    with pytest.raises(UnknownKeywordError, match="did you mean"):
        simulate(P, LAWS["fixed-time"](), REF, method="rk4")
    with pytest.raises(UnknownKeywordError, match="options="):
        simulate(P, LAWS["fixed-time"](), REF, max_steps=10)
    with pytest.raises(UnknownKeywordError):
        simulate(P, LAWS["fixed-time"](), REF, gravity_compensation=True)
    with pytest.raises(InvalidParameterError, match="initial_condition="):
        simulate(P, LAWS["fixed-time"](), REF, x0="on_reference")


@pytest.mark.slow
def test_an_arm_is_reduced_by_the_driver_and_its_runaway_is_diverged():
    """planar2 (issue 22's case: K × 0.9 runs away under the fixed-time law): the reduced
    run says DIVERGED with nan metrics; the nominal arm's metrics are reduce_result's."""
    from flexjoint.models.arm import ElasticJointArm
    from flexjoint.trajectories.joint_space import joint_plan

    arm = ElasticJointArm.from_robot("planar2")
    plan = joint_plan("flat9", np.zeros(2), np.radians([60.0, -30.0]), 1.5)
    ctrl = FixedTimeNTSMC(xi=0.35)
    ok = simulate(arm, ctrl, plan, (0.0, 3.0), reduce=True)
    want = reduce_result(simulate(arm, ctrl, plan, (0.0, 3.0)))
    assert ok.success and ok.metadata["reduce"]["where"].startswith("driver")
    for k in METRICS:
        assert ok.metrics[k] == float(want[k]), k
    soft = simulate(arm.replace(K=arm.K * 0.9), ctrl, plan, (0.0, 3.0), model=arm,
                    reduce=True, on_failure="flag")
    assert soft.diverged and not soft.success
    assert "joint 1's link error" in soft.message
    assert all(math.isnan(v) for v in soft.metrics.values())
