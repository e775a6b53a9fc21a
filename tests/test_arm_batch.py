"""Batches of arms in one simulate call (ArmBatch, issue 25): equal to the arms one by one."""

from __future__ import annotations

import numpy as np
import pytest

import flexjoint as fj
from flexjoint.analysis.arm_vibration import (
    make_arm_controller,
    perturbed_arm,
    simulated_residual,
    simulated_residuals,
)
from flexjoint.errors import InvalidParameterError
from flexjoint.models.arm import ElasticJointArm
from flexjoint.models.arm_batch import ArmBatch
from flexjoint.optimize.arm_problem import ArmMove, plan_quintic

UR5_START = np.radians([0, -90, 90, -90, -90, 0])
UR5_GOAL = np.radians([30, -60, 60, -90, -90, 0])


def _case(robot):
    arm = ElasticJointArm.from_robot(robot).replace(torque_limit=np.inf)
    if robot == "ur5":
        move = ArmMove(arm, UR5_START, UR5_GOAL, t_f=1.5)
    else:
        move = ArmMove(arm, np.zeros(2), np.radians([60.0, -30.0]), t_f=1.5)
    plan = plan_quintic(move)
    ref = plan.motor_reference
    ctrl = make_arm_controller("pd-feedforward", arm, move.goal, ref)
    n = arm.n_joints
    th0 = ref.evaluate(np.zeros(()), 1)
    x0 = np.concatenate([np.asarray(plan.link_plan.evaluate(np.zeros(()), 0)[0]), np.zeros(n),
                         th0[0], np.zeros(n)])
    arms = [arm, perturbed_arm(arm, stiffness_scale=0.8), perturbed_arm(arm, stiffness_scale=1.2),
            perturbed_arm(arm, payload_scale=1.5)]
    return arm, move, plan, ref, ctrl, x0, arms


def _rel(a, b):
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


@pytest.mark.parametrize("robot,t_end", [("planar2", 3.0), ("ur5", 0.05)])
def test_batch_equals_one_by_one(robot, t_end):
    """Every arm of a batch (stiffness x0.8/x1.2 need other RK4 substeps than nominal on UR5,
    a payload-scaled plant has its own chain) equals its single run to <= 1e-12 relative."""
    arm, _move, plan, ref, ctrl, x0, arms = _case(robot)
    kw = dict(t_span=(0.0, t_end), model=arm, feedforward=plan.feedforward, dt=1e-3)
    res = fj.simulate(ArmBatch(arms), ctrl, ref, x0=np.tile(x0, (len(arms), 1)), **kw)
    assert res.x.shape[1] == len(arms)
    for i, a in enumerate(arms):
        one = fj.simulate(a, ctrl, ref, x0=x0, **kw)
        assert res.t.shape == one.t.shape
        assert _rel(res.x[:, i], one.x) <= 1e-12
        assert _rel(res.per_joint("tau")[:, i], one.per_joint("tau")) <= 1e-12


def test_simulated_residuals_equal_single_calls():
    arm, move, plan, _ref, _ctrl, _x0, arms = _case("planar2")
    many = simulated_residuals(move, plan, arms, settle=0.5)
    for a, r in zip(arms, many, strict=True):
        one = simulated_residual(move, plan, arm=a, settle=0.5)
        assert abs(r.residual_rad - one.residual_rad) <= 1e-12 * one.residual_rad
        assert r.info["peak_motor_torque_Nm"] == pytest.approx(one.info["peak_motor_torque_Nm"],
                                                               rel=1e-12)


def test_simulated_residuals_diverged_run_is_the_single_error():
    """A run that diverges in the batch comes back as the exception its single call raises."""
    arm = ElasticJointArm.from_robot("planar2").replace(torque_limit=np.inf)
    move = ArmMove(arm, np.zeros(2), np.radians([60.0, -30.0]), t_f=1.5,
                   controller="fixed-time")
    plan = plan_quintic(move)
    soft = perturbed_arm(arm, stiffness_scale=0.5)      # the paper's gains run away here
    out = simulated_residuals(move, plan, [arm, soft], settle=0.5)
    with pytest.raises(Exception) as info:
        simulated_residual(move, plan, arm=soft, settle=0.5)
    assert type(out[1]) is type(info.value)
    assert str(out[1]) == str(info.value)
    assert out[0].residual_rad == simulated_residual(move, plan, settle=0.5).residual_rad


def test_arm_batch_bad_input():
    p2 = ElasticJointArm.from_robot("planar2")
    ur5 = ElasticJointArm.from_robot("ur5")
    with pytest.raises(InvalidParameterError, match="non-empty"):
        ArmBatch([])
    with pytest.raises(InvalidParameterError, match="arm 1 .* differs in structure.*6 joints"):
        ArmBatch([p2, ur5])
    with pytest.raises(InvalidParameterError, match="arm 1 is a str"):
        ArmBatch([p2, "ur5"])
    assert issubclass(InvalidParameterError, ValueError)


def test_arm_batch_mismatched_initial_states():
    arm, _move, plan, ref, ctrl, x0, arms = _case("planar2")
    with pytest.raises(InvalidParameterError, match="batch sizes disagree"):
        fj.simulate(ArmBatch(arms[:3]), ctrl, ref, x0=np.tile(x0, (2, 1)), t_span=(0.0, 0.1),
                    model=arm, feedforward=plan.feedforward)


def test_chain_aba_equals_pinocchio():
    pin = pytest.importorskip("pinocchio")
    from flexjoint._compiled.arm import ABA_WS_PER_JOINT, ABA_WS_SHARED, chain_aba
    from flexjoint._compiled.chain import pack_chain

    rng = np.random.default_rng(3)
    for robot in ("ur5", "panda"):
        arm = ElasticJointArm.from_robot(robot)
        model = arm.links.model
        data = model.createData()
        chain = pack_chain(arm.links)
        n = int(chain[0])
        ws = np.empty(n * ABA_WS_PER_JOINT + ABA_WS_SHARED)
        for _ in range(5):
            q, v, tau = rng.normal(size=n), rng.normal(size=n), 10.0 * rng.normal(size=n)
            out = np.empty(n)
            chain_aba(chain, q, v, tau, out, ws)
            ref = np.asarray(pin.aba(model, data, q, v, tau))
            assert _rel(out, ref) <= 1e-12


def test_kernel_envelope_is_the_drivers():
    from flexjoint.simulation.backends.arm import ENVELOPE_RAD
    from flexjoint.simulation.driver import ENVELOPE_RAD as DRIVER

    assert ENVELOPE_RAD == DRIVER


def test_open_loop_runaway_stops_early_and_is_diverged():
    """An open-loop replay that runs away (planar2 quintic, K x0.8) is reported diverged
    (non-finite residual) as before, the kernel stopping where the link left the envelope."""
    arm = ElasticJointArm.from_robot("planar2").replace(torque_limit=np.inf)
    move = ArmMove(arm, np.zeros(2), np.radians([60.0, -30.0]), t_f=1.5)
    plan = plan_quintic(move)
    r = simulated_residual(move, plan, controller="open-loop",
                           arm=perturbed_arm(arm, stiffness_scale=0.8))
    assert not np.isfinite(r.residual_rad)
    assert r.message and r.message != "ok"


def test_compare_planners_batched_cases_equal_single_runs():
    """arm compare's batched closed loops (cases + sensitivity scales) are the single runs."""
    from flexjoint.experiments.arm_compare import case_keys, compare_planners

    arm = ElasticJointArm.from_robot("planar2").replace(torque_limit=np.inf)
    move = ArmMove(arm, np.zeros(2), np.radians([60.0, -30.0]), t_f=1.5, settle=0.5)
    res = compare_planners(move, planners=("quintic",), open_loop=False,
                           sensitivity_scales=(0.9, 1.0), mujoco=False, band_points=0)
    plan = plan_quintic(move)
    arms = [arm, perturbed_arm(arm, stiffness_scale=0.8), perturbed_arm(arm, stiffness_scale=1.2),
            perturbed_arm(arm, payload_scale=1.5)]
    row = res["planners"][0]["residual_rad"]
    for key, a in zip(case_keys(), arms, strict=True):
        assert row[key] == simulated_residual(move, plan, arm=a).residual_rad
    curve = res["sensitivity"]["residual_rad"]["quintic"]
    assert curve[0] == simulated_residual(move, plan, arm=perturbed_arm(
        arm, stiffness_scale=0.9)).residual_rad
    assert curve[1] == row["nominal"]
