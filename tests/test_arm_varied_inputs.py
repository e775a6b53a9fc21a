"""Inputs the other tests never varied (issue 26, item 7): a nonzero ``--start`` on every arm
command (the degrees conversion) and the exact feed-forward identity with link damping and
motor friction on."""

from __future__ import annotations

import json

import numpy as np
import pytest

from flexjoint.cli import main
from flexjoint.models.arm import ElasticJointArm
from flexjoint.trajectories.arm_feedforward import ArmMotorReference
from flexjoint.trajectories.joint_space import joint_plan


def _run(capsys, *argv):
    try:
        rc = main(list(argv))
    except SystemExit as exc:
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, err


START = (25.0, -40.0)
GOAL = (60.0, -30.0)


# ------------------------------------------------------------------ exact feed-forward identity
def _identity_errors(arm, plan, t):
    """On the reference with τ_ff applied: |q̈ − q̈_d| and |θ̈ − θ̈_d| (max over t, joints)."""
    ref = ArmMotorReference(arm, plan, "exact")
    n = arm.n_joints
    q = plan.evaluate(t, 2)
    th = ref.evaluate(t, 2)
    x = np.concatenate([q[0], q[1], th[0], th[1]], axis=-1)
    xd = arm.dynamics(0.0, x, ref.torque(t))
    return (np.abs(xd[..., n:2 * n] - q[2]).max(), np.abs(xd[..., 3 * n:] - th[2]).max(),
            np.abs(q[2]).max(), np.abs(th[2]).max())


def test_exact_feedforward_identity_with_link_damping_planar2():
    arm = ElasticJointArm.from_robot("planar2", D_l=[0.4, 0.15], F_m=[0.03, 0.01])
    plan = joint_plan("flat9", np.radians(START), np.radians(GOAL), 1.2)
    t = np.linspace(0.0, 1.2, 97)
    eq, eth, sq, sth = _identity_errors(arm, plan, t)
    # closed-form jets: rounding only
    assert eq <= 1e-12 * max(sq, 1.0) and eth <= 1e-10 * max(sth, 1.0), (eq, eth)
    # the same check must fail if the damping were applied to q instead of q'
    ref = ArmMotorReference(arm, plan, "exact")
    q = plan.evaluate(t, 2)
    wrong = arm.replace(D_l=np.zeros(2))          # the plan's accelerations need D_l q'
    th = ref.evaluate(t, 2)
    x = np.concatenate([q[0], q[1], th[0], th[1]], axis=-1)
    off = np.abs(wrong.dynamics(0.0, x, ref.torque(t))[..., 2:4] - q[2]).max()
    assert off > 1e3 * max(eq, 1e-15)


def test_exact_feedforward_identity_with_link_damping_urdf():
    pytest.importorskip("pinocchio")
    arm = ElasticJointArm.from_robot("ur5", D_l=2.0, F_m=0.5)
    start = np.radians([0.0, -60.0, 60.0, 0.0, 30.0, 0.0])
    goal = np.radians([30.0, -30.0, 30.0, 20.0, 0.0, 10.0])
    plan = joint_plan("flat9", start, goal, 1.5)
    eq, eth, sq, sth = _identity_errors(arm, plan, np.linspace(0.05, 1.45, 15))
    # q'': RNEA/ABA round trip; theta'': the 4th-order finite difference of tau'' (~1e-10 rel)
    assert eq <= 1e-9 * max(sq, 1.0) and eth <= 1e-6 * max(sth, 1.0), (eq, eth)


def test_exact_feedforward_with_link_damping_tracks_in_simulation(capsys):
    """Closed loop through the compiled backend: on the reference, with D_l and F_m on, the
    exact feed-forward leaves the links on the plan (the loop has nothing to correct)."""
    from flexjoint.analysis.arm_tracking import track_arm

    arm = ElasticJointArm.from_robot("planar2", D_l=[0.4, 0.15], F_m=[0.03, 0.01])
    for ctrl in ("pd-feedforward", "fixed-time"):
        _res, m = track_arm(arm, np.radians(GOAL), start=np.radians(START), tf=1.2,
                            plan="flat9", feedforward="exact", controller=ctrl,
                            duration=1.6, x0="on_reference", dt=1e-3, sample_time=0.0)
        assert m["residual_vibration_rad"] <= 1e-7, (ctrl, m["residual_vibration_rad"])


# ------------------------------------------------------------------------- nonzero --start
def test_arm_track_nonzero_start_is_in_degrees(capsys, tmp_path):
    save = tmp_path / "run.npz"
    rc, out, err = _run(capsys, "arm", "track", "--start", *map(str, START), "--goal",
                        *map(str, GOAL), "--tf", "1.0", "--duration", "1.4", "--save",
                        str(save), "--sample-time", "0", "--x0", "on-reference", "--json")
    assert rc == 0, err
    data = np.load(save)
    x = data["x"]
    assert np.allclose(x[0, :2], np.radians(START), atol=1e-12)
    assert np.allclose(x[-1, :2], np.radians(GOAL), atol=1e-6)
    assert json.loads(out)["residual_vibration_rad"] <= 1e-7


def test_arm_compare_nonzero_start_is_in_degrees(capsys):
    rc, out, err = _run(capsys, "arm", "compare", "--start", *map(str, START), "--goal",
                        *map(str, GOAL), "--plan", "quintic", "flatness", "--no-open-loop",
                        "--no-mujoco", "--sensitivity", "1.0", "--json")
    assert rc == 0, err
    data = json.loads(out)
    assert data["move"]["start_deg"] == pytest.approx(list(START), abs=1e-12)
    # independent: the quintic's nominal residual of the same move built in radians
    from flexjoint.analysis.arm_vibration import simulated_residual
    from flexjoint.optimize.arm_planners import get_planner
    from flexjoint.optimize.arm_problem import ArmMove

    move = ArmMove(ElasticJointArm.from_robot("planar2"), np.radians(START), np.radians(GOAL),
                   t_f=1.5, controller="pd-feedforward")
    want = simulated_residual(move, get_planner("quintic")(move),
                              controller="pd-feedforward").residual_rad
    got = {r["name"]: r for r in data["planners"]}["quintic"]["residual_rad"]["nominal"]
    assert got == pytest.approx(want, rel=1e-9)


def test_arm_info_nonzero_pose_is_in_degrees(capsys):
    rc, out, err = _run(capsys, "arm", "info", "--q", *map(str, START), "--json")
    assert rc == 0, err
    arm = ElasticJointArm.from_robot("planar2")
    assert np.allclose(json.loads(out)["gravity_torque_Nm"], arm.gravity(np.radians(START)),
                       rtol=1e-13)


def test_arm_sweep_nonzero_start_is_in_degrees(capsys):
    """A sweep row with a nonzero start equals ``arm track`` with the same --start, and
    differs from the run from 0 (so the start reaches the simulation, in degrees)."""
    from flexjoint.studies.runner import run_chunked
    from flexjoint.studies.sweep import SweepTask, design_from_strings

    settings = ["arm.robot=planar2", f"move.start_deg.2={START[1]}", f"move.goal_deg.1={GOAL[0]}",
                f"move.goal_deg.2={GOAL[1]}", "move.tf=1.0", "simulation.duration=1.5",
                "move.plan=quintic", "controller.kind=pd-feedforward"]
    d = design_from_strings([f"move.start_deg.1=0,{START[0]}"], [], settings,
                            command="arm-track")
    table = run_chunked(SweepTask(d), d.n_runs, chunk_size=1, seed=0).data
    rc, out, err = _run(capsys, "arm", "track", "--start", *map(str, START), "--goal",
                        *map(str, GOAL), "--tf", "1.0", "--duration", "1.5", "--plan",
                        "quintic", "--controller", "pd-feedforward", "--x0", "on-reference",
                        "--json")
    assert rc == 0, err
    ref = json.loads(out)
    peak = max(ref["peak_motor_torque_Nm"])
    assert table["peak_torque_Nm"][1] == pytest.approx(peak, rel=1e-12)
    assert table["peak_torque_Nm"][0] != pytest.approx(peak, rel=1e-3)
