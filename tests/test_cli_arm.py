"""``flexjoint arm info`` (issue 11): JSON keys, numbers, and one-line input errors."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from flexjoint.cli import main

pytest.importorskip("pinocchio")


def _run(capsys, *argv):
    try:
        rc = main(list(argv))
    except SystemExit as exc:  # argparse errors
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, err


def test_arm_info_planar2_json(capsys):
    rc, out, err = _run(capsys, "arm", "info", "--robot", "planar2", "--q", "30", "-45", "--json")
    assert rc == 0, err
    data = json.loads(out)
    for key in ("robot", "joints", "mass_matrix", "gravity_torque_Nm", "static_motor_angles_deg",
                "held_motor_mode_frequencies_hz"):
        assert key in data
    assert data["robot"] == "planar2" and data["joints"] == 2
    from flexjoint.analysis.modes import held_motor_modes
    from flexjoint.models.arm import ElasticJointArm

    arm = ElasticJointArm.from_robot("planar2")
    q = np.radians([30.0, -45.0])
    assert np.allclose(data["mass_matrix"], arm.links.mass_matrix(q), atol=1e-15, rtol=0)
    assert np.allclose(data["gravity_torque_Nm"], arm.gravity(q), atol=1e-13, rtol=0)
    assert np.allclose(np.radians(data["static_motor_angles_deg"]),
                       q + arm.gravity(q) / arm.K, atol=1e-13, rtol=0)
    f = data["held_motor_mode_frequencies_hz"]
    assert f == sorted(f)
    assert np.allclose(f, held_motor_modes(arm, q).frequencies_hz, rtol=1e-14)
    # the loop's link modes are eigenvalues of the finite-difference closed loop
    from flexjoint.analysis.arm_vibration import closed_loop_modes

    cl = closed_loop_modes(arm, q, "pd-feedforward").frequencies_hz
    for fk in data["loop_mode_frequencies_hz"]:
        assert np.min(np.abs(cl - fk)) < 1e-6 * fk
    assert np.all(np.asarray(data["loop_mode_frequencies_hz"]) < np.asarray(f))


@pytest.mark.parametrize("robot,n", [("ur5", 6), ("panda", 7)])
def test_arm_info_urdf_robots(capsys, robot, n):
    rc, out, err = _run(capsys, "arm", "info", "--robot", robot, "--json")
    assert rc == 0, err
    data = json.loads(out)
    assert data["joints"] == n and len(data["held_motor_mode_frequencies_hz"]) == n
    assert all(v is None or v > 0 for v in data["held_motor_mode_frequencies_hz"])


def test_arm_info_names_loop_gains_and_zeroes_rounding(capsys):
    rc, out, err = _run(capsys, "arm", "info", "--robot", "ur5", "--json")
    assert rc == 0, err
    data = json.loads(out)
    from flexjoint.control.pd_feedforward import MotorPDFeedforward
    from flexjoint.models.arm import ElasticJointArm

    arm = ElasticJointArm.from_robot("ur5")
    g = arm.gravity(np.zeros(6))
    # rounding residue (|g| <= 1e-12 max|g|) prints as exactly 0, the rest unchanged
    small = np.abs(g) <= 1e-12 * np.abs(g).max()
    assert small.any() and np.any(g[small] != 0.0)     # the raw values are not exactly 0
    assert all(data["gravity_torque_Nm"][i] == 0.0 for i in np.flatnonzero(small))
    assert np.allclose(np.asarray(data["gravity_torque_Nm"])[~small], g[~small], rtol=1e-15)
    M = np.asarray(data["mass_matrix"])
    Mraw = arm.links.mass_matrix(np.zeros(6))
    tiny = np.abs(Mraw) <= 1e-12 * np.abs(Mraw).max()
    assert np.all(M[tiny] == 0.0) and np.allclose(M[~tiny], Mraw[~tiny], rtol=1e-15)
    pd = MotorPDFeedforward.for_arm(arm)
    gains = data["loop_gains"]
    assert gains["pd-feedforward"]["kp_Nm_per_rad"] == pd.kp.tolist()
    assert gains["pd-feedforward"]["kd_Nms_per_rad"] == pd.kd.tolist()
    assert gains["fixed-time"]["xi"] == 0.35
    assert data["loop"] == "pd-feedforward"
    z = data["loop_mode_damping_ratio"]
    assert len(z) == 6 and all(0.0 <= v < 1.0 for v in z)
    assert "mode_frequencies_hz" not in data and "pd_feedforward_link_damping" not in data


def test_arm_info_default_pose_is_inside_the_limits(capsys):
    rc, out, err = _run(capsys, "arm", "info", "--robot", "panda", "--json")
    assert rc == 0, err
    q = np.radians(json.loads(out)["q_deg"])
    from flexjoint.models.arm import ElasticJointArm

    links = ElasticJointArm.from_robot("panda").links
    assert np.all(q >= links.lower_limits) and np.all(q <= links.upper_limits)
    assert q[3] == links.upper_limits[3]    # joint 4: 0 is outside [-176, -4] deg


def test_arm_info_text(capsys):
    rc, out, _ = _run(capsys, "arm", "info", "--q", "30", "-45")
    assert rc == 0
    assert "held-motor mode frequencies [Hz]" in out and "[deg]" in out


@pytest.mark.parametrize("argv,needle", [
    (["--robot", "kuka"], "planar2, ur5, panda"),
    (["--robot", "ur5", "--q", "1", "2"], "--q has 2 values, expected 6"),
    (["--robot", "ur5", "--stiffness", "1", "2"], "--stiffness for robot 'ur5' has 2 values, "
                                                  "expected 6"),
    (["--robot", "planar2", "--q", "nan", "0"], "expected a finite number"),
])
def test_arm_info_bad_input_exits_2_one_line(capsys, argv, needle):
    rc, out, err = _run(capsys, "arm", "info", *argv)
    assert rc == 2
    assert needle in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_arm_info_bad_urdf_names_file_and_element(capsys, tmp_path):
    bad = tmp_path / "broken.urdf"
    bad.write_text("<robot name='r'><link name='a'/><joint name='j1' type='revolute'>"
                   "<parent link='a'/><child link='nowhere'/></joint></robot>")
    rc, _, err = _run(capsys, "arm", "info", "--robot", str(bad))
    assert rc == 2
    assert "broken.urdf" in err and "joint name='j1'" in err and "nowhere" in err


def test_arm_info_urdf_with_options(capsys, tmp_path):
    from flexjoint.models.links import Planar2Links

    urdf = tmp_path / "p2.urdf"
    urdf.write_text(Planar2Links().to_urdf())
    rc, _, err = _run(capsys, "arm", "info", "--robot", str(urdf))
    assert rc == 2 and "needs per-joint K and B" in err
    rc, out, err = _run(capsys, "arm", "info", "--robot", str(urdf), "--stiffness", "200", "100",
                        "--motor-inertia", "0.05", "0.02", "--q", "30", "-45", "--json")
    assert rc == 0, err
    ref = _run(capsys, "arm", "info", "--q", "30", "-45", "--json")[1]
    got, want = json.loads(out), json.loads(ref)
    assert np.allclose(got["held_motor_mode_frequencies_hz"],
                       want["held_motor_mode_frequencies_hz"], rtol=1e-12)
    assert math.isclose(got["gravity_torque_Nm"][0], want["gravity_torque_Nm"][0], rel_tol=1e-12)


# ------------------------------------------------------------------------------ arm track
@pytest.mark.slow
def test_arm_track_planar2_json_keys_and_numbers(capsys, tmp_path):
    plot = tmp_path / "track.png"
    save = tmp_path / "track.npz"
    rc, out, err = _run(capsys, "arm", "track", "--robot", "planar2", "--start", "0", "0",
                        "--goal", "40", "-20", "--tf", "1.0", "--duration", "1.5",
                        "--plot", str(plot), "--save", str(save), "--sample-time", "0", "--json")
    assert rc == 0, err
    data = json.loads(out)
    for key in ("robot", "joints", "convergence_time_s", "residual_vibration_rad",
                "peak_motor_torque_Nm", "saturated", "wall_s"):
        assert key in data
    assert data["joints"] == 2 and len(data["convergence_time_s"]) == 2
    assert data["residual_vibration_rad"] <= 1e-8   # exact feed-forward, continuous loop
    assert data["saturated"] is False
    assert data["solver"] == "arm-compiled"
    assert plot.read_bytes().startswith(b"\x89PNG") and save.exists()


def test_arm_track_static_leaves_vibration_and_limits_saturate(capsys):
    base = ["arm", "track", "--goal", "40", "-20", "--tf", "1.0", "--duration", "1.6",
            "--json"]
    rc, out, _ = _run(capsys, *base, "--feedforward", "static")
    assert rc == 0
    static = json.loads(out)
    assert static["residual_vibration_rad"] > 1e-5
    rc, out, _ = _run(capsys, *base, "--torque-limit", "8", "2")
    assert rc == 0
    lim = json.loads(out)
    assert lim["saturated"] is True
    assert lim["peak_motor_torque_Nm"][0] <= 8.0 + 1e-12


@pytest.mark.slow
def test_arm_track_pd_gravity_and_mujoco_check(capsys):
    pytest.importorskip("mujoco")
    rc, out, err = _run(capsys, "arm", "track", "--goal", "20", "-10", "--tf", "0.5",
                        "--duration", "0.8", "--controller", "pd-gravity", "--check-mujoco",
                        "--json")
    assert rc == 0, err
    data = json.loads(out)
    # sampled at 2 kHz: MuJoCo replays the held torque and agrees over the whole run
    assert data["sample_time_s"] == 5e-4
    assert data["mujoco_max_abs_diff_rad"] <= 1e-5
    assert data["mujoco_vs_open_loop_replay_max_abs_diff_rad"] <= 1e-5
    # continuous loop: the torque record is interpolated linearly (agreement until t_f)
    rc, out, err = _run(capsys, "arm", "track", "--goal", "20", "-10", "--tf", "0.5",
                        "--duration", "0.8", "--controller", "pd-gravity", "--check-mujoco",
                        "--sample-time", "0", "--json")
    assert rc == 0, err
    assert json.loads(out)["mujoco_max_abs_diff_until_tf_rad"] <= 1e-5


@pytest.mark.slow
def test_arm_track_default_move_mujoco_agrees_over_the_whole_run(capsys):
    """Issue 26: arm track --goal 60 -30 --check-mujoco (defaults) agrees to <= 1e-5 rad over
    the whole run (the held torque of the sampled loop replayed at the same instants)."""
    pytest.importorskip("mujoco")
    rc, out, err = _run(capsys, "arm", "track", "--goal", "60", "-30", "--check-mujoco",
                        "--json")
    assert rc == 0, err
    data = json.loads(out)
    assert data["controller"] == "pd-feedforward"
    assert data["mujoco_max_abs_diff_rad"] <= 1e-5


@pytest.mark.parametrize("argv,needle", [
    (["--goal", "1"], "--goal has 1 values, expected 2"),
    (["--robot", "ur5", "--goal", "1", "2"], "--goal has 2 values, expected 6"),
    (["--goal", "1", "2", "--torque-limit", "1", "2", "3"], "--torque-limit has 3 values"),
    (["--goal", "1", "2", "--damping", "0.1", "0.1"], "needs --damping 0"),
    (["--goal", "1", "2", "--tf", "2", "--duration", "1"], "--duration must be > --tf"),
    (["--goal", "1", "2", "--controller", "lqr"], "invalid choice"),
    ([], "required: --goal"),
    (["--robot", "kuka", "--goal", "1"], "planar2, ur5, panda"),
])
def test_arm_track_bad_input(capsys, argv, needle):
    rc, _, err = _run(capsys, "arm", "track", *argv)
    assert rc == 2
    assert needle in err and len(err.strip().splitlines()) == 1


def test_arm_track_config_file(capsys, tmp_path):
    cfg = tmp_path / "track.toml"
    cfg.write_text('goal_deg = [30.0, -10.0]\ntf = 0.8\nduration = 1.2\nfeedforward = "static"\n'
                   '[arm]\nK = [300.0, 150.0]\n')
    rc, out, err = _run(capsys, "arm", "track", "--config", str(cfg), "--json")
    assert rc == 0, err
    data = json.loads(out)
    assert data["feedforward"] == "static" and data["tf_s"] == 0.8
    cfg.write_text('goal_deg = [30.0, -10.0]\ngoall = 3\n')
    rc, _, err = _run(capsys, "arm", "track", "--config", str(cfg))
    assert rc == 2 and "goall" in err


def test_assumed_robot_data_is_said_with_every_result(capsys):
    rc, out, err = _run(capsys, "arm", "info", "--robot", "ur5")
    assert rc == 0, err
    assert "note: ur5's joint stiffness K and rotor inertia" in out and "assumed" in out
    rc, out, err = _run(capsys, "arm", "info", "--robot", "panda", "--json")
    assert "panda's joint stiffness K" in json.loads(out)["assumptions"][0]
    # overriding one leaves the other named; overriding both: nothing assumed
    rc, out, err = _run(capsys, "arm", "info", "--robot", "ur5", "--stiffness", "2e4", "--json")
    (note,) = json.loads(out)["assumptions"]
    assert "rotor inertia" in note and "stiffness K" not in note
    rc, out, err = _run(capsys, "arm", "info", "--robot", "ur5", "--stiffness", "2e4",
                        "--motor-inertia", "0.3", "--json")
    assert json.loads(out)["assumptions"] == []
    rc, out, err = _run(capsys, "arm", "info", "--json")
    assert json.loads(out)["assumptions"] == []


@pytest.mark.slow
def test_report_says_the_ur5_data_is_assumed():
    from flexjoint.experiments.arm_compare import recorded_comparison
    from flexjoint.presentation.report import _arm_recorded_studies

    rec = recorded_comparison("ur5")
    if rec is None:
        pytest.skip("no recorded UR5 comparison shipped")
    (sec,) = _arm_recorded_studies({"recorded": {"ur5": rec}})
    assert any(p.startswith("Assumed robot data: ur5's joint stiffness") for p in
               sec["paragraphs"])


def test_arm_track_notes_a_reference_velocity_jump(capsys):
    from flexjoint.models.arm import ElasticJointArm
    from flexjoint.trajectories.arm_feedforward import ArmMotorReference
    from flexjoint.trajectories.joint_space import joint_plan

    base = ["arm", "track", "--goal", "30", "-10", "--tf", "1.0", "--duration", "1.2", "--json"]
    rc, out, err = _run(capsys, *base, "--plan", "quintic")
    assert rc == 0, err
    (note,) = json.loads(out)["notes"]
    # independent: the jump of the exact reference's velocity across t_f
    arm = ElasticJointArm.from_robot("planar2")
    plan = joint_plan("quintic", np.zeros(2), np.radians([30.0, -10.0]), 1.0)
    ref = ArmMotorReference(arm, plan, "exact")
    jump = max(np.abs(ref.evaluate(np.array([t + 1e-9]), 1)[1][0]
                      - ref.evaluate(np.array([t - 1e-9]), 1)[1][0]).max() for t in (0.0, 1.0))
    assert jump > 1e-3 and f"up to {jump:.3g} rad/s" in note
    rc, out, err = _run(capsys, *base)               # flat9: continuous, no note
    assert json.loads(out)["notes"] == []


def test_arm_track_says_where_the_arm_starts_when_start_is_not_zero(run_cli):
    """--start without --x0: the arm starts at rest at 0 (the one --x0 default), and the
    command says so once with the fix; with --x0 on-reference it starts on the plan and
    says nothing (and then tracks far better: the independent check of the note's claim)."""
    base = ("arm", "track", "--start", "10", "20", "--goal", "60", "-30", "--tf", "0.5",
            "--duration", "1", "--json")
    rc, out, err = run_cli(*base)
    assert rc == 0, err
    notes = [ln for ln in err.splitlines() if "starts at rest at 0 deg" in ln]
    assert len(notes) == 1 and "--x0 on-reference" in notes[0] and "(10, 20)" in notes[0]
    rc2, out2, err2 = run_cli(*base, "--x0", "on-reference")
    assert rc2 == 0, err2
    assert "starts at rest at 0 deg" not in err2
    import json

    r0 = json.loads(out)["residual_vibration_rad"]
    r1 = json.loads(out2)["residual_vibration_rad"]
    assert r1 < 0.1 * r0
