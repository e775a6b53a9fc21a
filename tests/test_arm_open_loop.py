"""The arm open-loop replay on the compiled backend (issue 25, item 2) against the scipy
DOP853 replay that evaluates the feed-forward torque in Python (the independent reference),
and the adaptive kernel on a tabulated plan with dense breaks."""

from __future__ import annotations

import numpy as np
import pytest

from flexjoint.analysis import arm_vibration as av
from flexjoint.analysis.arm_vibration import perturbed_arm, simulated_residual
from flexjoint.models.arm import ElasticJointArm
from flexjoint.optimize.arm_planners import get_planner
from flexjoint.optimize.arm_problem import ArmMove


@pytest.fixture(scope="module")
def planar2():
    return ElasticJointArm.from_robot("planar2")


@pytest.fixture(scope="module")
def short_move(planar2):
    return ArmMove(planar2, np.zeros(2), np.radians([20.0, -10.0]), t_f=0.6, settle=0.3)


def test_arm_move_defaults_to_the_robust_loop(planar2):
    assert ArmMove(planar2, np.zeros(2), np.radians([10.0, 0.0])).controller == \
        "pd-feedforward"


def _scipy_replay(move, plan, arm, monkeypatch):
    with monkeypatch.context() as m:
        m.setattr(av, "_open_loop_compiled", lambda *a, **k: None)
        return simulated_residual(move, plan, arm=arm, controller="open-loop",
                                  keep_series=True)


@pytest.mark.slow
@pytest.mark.parametrize("planner", ["flatness", "zvd-multimode"])
def test_compiled_open_loop_matches_the_scipy_replay(planar2, short_move, planner,
                                                    monkeypatch):
    """Same torque replayed, same motion: the compiled feed-forward (closed form, shaped
    impulse train in the kernel) against scipy DOP853 calling ArmMotorReference.torque."""
    plan = get_planner(planner)(short_move)
    arm = perturbed_arm(planar2, payload_scale=1.5)
    fast = simulated_residual(short_move, plan, arm=arm, controller="open-loop",
                              keep_series=True)
    ref = _scipy_replay(short_move, plan, arm, monkeypatch)
    assert fast.info["backend"].startswith("arm-compiled")
    assert ref.info["backend"].startswith("scipy")
    q1, q2 = np.asarray(fast.info["q"]), np.asarray(ref.info["q"])
    assert q1.shape == q2.shape
    assert np.all(np.isfinite(q1))
    assert np.abs(q1 - q2).max() < 1e-6
    assert fast.residual_rad == pytest.approx(ref.residual_rad, rel=1e-5, abs=1e-8)
    tau1 = np.asarray(fast.info["tau"])
    tau2 = np.asarray(ref.info["tau"])
    assert np.abs(tau1 - tau2).max() < 1e-5 * max(1.0, np.abs(tau2).max())


def test_a_runaway_open_loop_is_reported_not_measured(planar2):
    """The quintic's static feed-forward replayed open loop whirls the arm: the one door's
    envelope (a link more than π off its plan) makes the residual non-finite, with why."""
    move = ArmMove(planar2, np.zeros(2), np.radians([60.0, -30.0]), t_f=1.5)
    r = simulated_residual(move, get_planner("quintic")(move), controller="open-loop")
    assert not np.isfinite(r.residual_rad)
    assert "envelope" in r.message


def test_adaptive_kernel_crosses_the_end_of_a_tabulated_plan(planar2):
    """A tabulated plan (knots every 2 ms, each a break) followed by a long rest: the
    adaptive step must not grow without bound on the clipped short steps (it overflowed to
    inf and stalled at the plan's end). Checked against the fixed-step kernel."""
    from flexjoint.control.pd_feedforward import MotorPDFeedforward
    from flexjoint.simulation import simulate

    move = ArmMove(planar2, np.zeros(2), np.radians([20.0, -10.0]), t_f=0.6, settle=0.3)
    plan = get_planner("time-varying-shaping")(move)
    ref = plan.motor_reference
    ctrl = MotorPDFeedforward.for_arm(planar2, ref).with_sample_time(0.0)
    kw = dict(model=planar2, initial_condition="on_reference", dt=1e-3)
    a = simulate(planar2, ctrl, ref, (0.0, 0.9), solver="arm-compiled", rtol=1e-10,
                 atol=1e-12, **kw)
    b = simulate(planar2, ctrl, ref, (0.0, 0.9), solver="arm-compiled-rk4",
                 **{**kw, "dt": 1e-4}, save_every=10)
    assert a.success and b.success
    assert np.abs(a.x - b.x).max() < 1e-6


def test_open_loop_table_row_with_a_runaway_peak():
    """A replay that ran away has no peak torque (None per joint): the row says "-"."""
    from flexjoint.experiments.arm_compare import comparison_rows

    cases = ("nominal", "stiffness_x0.80", "stiffness_x1.20", "payload_x1.50")
    row = {"name": "quintic", "success": True, "duration_s": 1.5,
           "residual_rad": dict.fromkeys(cases, 1e-3),
           "open_loop_residual_rad": {**dict.fromkeys(cases), "payload_x1.50": 0.38},
           "peak_motor_torque_Nm": [1.0, 2.0], "open_loop_peak_motor_torque_Nm": [None, None]}
    res = {"move": {"stiffness_band": [0.8, 1.2], "payload_scale": 1.5}, "planners": [row]}
    (r,) = comparison_rows(res, open_loop=True)
    assert r == ["quintic", "1.5", "diverged", "diverged", "diverged", "0.38", "-, -"]


def test_quintic_notch_is_the_smallest_residual_inside_the_band(planar2):
    """The refinement corner of robust-minmax: inside the band, not above its grid
    neighbours (an independent evaluation of the quintic's closed loop there)."""
    from flexjoint.optimize.arm_problem import plan_quintic
    from flexjoint.optimize.arm_pso import _quintic_notch

    move = ArmMove(planar2, np.zeros(2), np.radians([60.0, -30.0]), t_f=1.5)
    got = _quintic_notch(move, move.controller, points=9)
    assert got is not None
    lo, hi = move.stiffness_band
    assert lo < got["scale"] < hi
    q = plan_quintic(move)

    def res(s):
        return simulated_residual(move, q, arm=perturbed_arm(planar2, stiffness_scale=s)
                                  ).residual_rad

    assert res(got["scale"]) == pytest.approx(got["residual_rad"], rel=1e-12)
    step = (hi - lo) / 8
    assert got["residual_rad"] <= min(res(got["scale"] - step), res(got["scale"] + step))
    assert got["residual_rad"] < 0.1 * res(lo)


@pytest.mark.parametrize("law", ["pd-feedforward", "fixed-time"])
def test_urdf_sampled_kernel_equals_numpy_zoh(law):
    """The URDF chain's sampled loop (the kernel skips the reference and the law between
    samples, the torque being held) against the numpy zero-order-hold RK4, same steps."""
    from flexjoint.analysis.arm_vibration import make_arm_controller
    from flexjoint.simulation import simulate
    from flexjoint.trajectories.arm_feedforward import ArmMotorReference
    from flexjoint.trajectories.joint_space import joint_plan

    ur5 = ElasticJointArm.from_robot("ur5")
    q0 = np.radians([0.0, -90.0, 90.0, -90.0, -90.0, 0.0])
    plan = joint_plan("quintic", q0, q0 + np.radians([30.0, 20.0, -20.0, 10.0, 10.0, 10.0]),
                      0.5)   # long against the kernel's 2 ms stencil of the reference
    ref = ArmMotorReference(ur5, plan, "none")      # no stencil: the law path alone
    ctrl = make_arm_controller(law, ur5, plan.end, ref)
    kw = dict(model=ur5, initial_condition="on_reference")
    a = simulate(ur5, ctrl, ref, (0.0, 0.05), **kw)
    b = simulate(ur5, ctrl, ref, (0.0, 0.05), solver="rk4-zoh", **kw)
    assert a.metadata["integrator"] == "arm-compiled-rk4"
    assert a.metadata["substeps"] == b.metadata["substeps"] > 1
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-10)
    np.testing.assert_allclose(a.tau, b.tau, rtol=1e-9, atol=1e-9)
