"""Checked robot inputs (issue 26, item 5): every bad robot input gives exit 2 with one line
naming the joint/element and the limit (CLI) or an InvalidParameterError (library)."""

from __future__ import annotations

import json
import os
import re

import numpy as np
import pytest

from flexjoint.cli import main
from flexjoint.errors import InvalidParameterError
from flexjoint.models.arm import ElasticJointArm, check_joint_limits, robot_data_dir
from flexjoint.models.links import Planar2Links

pytest.importorskip("pinocchio")


def _run(capsys, *argv):
    try:
        rc = main(list(argv))
    except SystemExit as exc:  # argparse errors
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, err


def _one_line_exit_2(capsys, argv, needle):
    rc, out, err = _run(capsys, *argv)
    assert rc == 2, (rc, out, err)
    assert re.search(needle, err), err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    return err


def _edited_urdf(tmp_path, pattern, repl, name="arm.urdf", count=0):
    text = re.sub(pattern, repl, Planar2Links().to_urdf(), count=count)
    path = tmp_path / name
    path.write_text(text)
    return path


_KB = ("--stiffness", "200", "100", "--motor-inertia", "0.05", "0.02")


# ------------------------------------------------------------------------------- joint limits
def test_pose_outside_urdf_limits_is_refused_and_can_be_allowed(capsys):
    err = _one_line_exit_2(capsys, ["arm", "info", "--robot", "ur5", "--q", "1000", "0", "0",
                                    "0", "0", "0"], r"--q\[1\] = 1000 deg is outside joint 1")
    assert "shoulder_pan_joint" in err and "[-360, 360] deg" in err
    assert "--allow-outside-limits" in err
    rc, out, err = _run(capsys, "arm", "info", "--robot", "ur5", "--q", "1000", "0", "0", "0",
                        "0", "0", "--allow-outside-limits", "--json")
    assert rc == 0, err
    assert json.loads(out)["q_deg"][0] == 1000.0


def test_panda_goal_outside_joint4_limits(capsys):
    # panda joint 4 is limited to [-176, -4] deg: the default start (all 0) and a goal of 90
    _one_line_exit_2(capsys, ["arm", "track", "--robot", "panda", "--goal", "0", "0", "0",
                              "90", "0", "0", "0"],
                     r"--start\[4\] = 0 deg \(default all 0\) is outside joint 4 "
                     r"\(panda_joint4\)'s limits \[-176")
    _one_line_exit_2(capsys, ["arm", "track", "--robot", "panda", "--start", "0", "0", "0",
                              "-90", "0", "90", "0", "--goal", "0", "0", "0", "90", "0", "90",
                              "0"], r"--goal\[4\] = 90 deg is outside joint 4")
    _one_line_exit_2(capsys, ["arm", "compare", "--robot", "panda", "--start", "0", "0", "0",
                              "-90", "0", "90", "0", "--goal", "0", "0", "0", "90", "0", "90",
                              "0"], r"--goal\[4\] = 90 deg is outside joint 4")


def test_check_joint_limits_library():
    arm = ElasticJointArm.from_robot("panda")
    lo, hi = arm.links.lower_limits, arm.links.upper_limits
    check_joint_limits(arm, 0.5 * (lo + hi))           # inside: no error
    q = 0.5 * (lo + hi)
    q[3] = hi[3] + 1e-3
    with pytest.raises(InvalidParameterError, match=r"q\[4\] = .* rad is outside joint 4"):
        check_joint_limits(arm, q)
    check_joint_limits(ElasticJointArm.from_robot("planar2"), [100.0, -100.0])  # no limits


# ------------------------------------------------------------------------------ URDF contents
@pytest.mark.parametrize("pattern,repl,needle", [
    (r'iyy="[^"]*"', 'iyy="nan"', r"<link name='link1'>: <inertia iyy='nan'> is not a finite"),
    (r'iyy="[^"]*"', 'iyy="inf"', r"<inertia iyy='inf'> is not a finite"),
    (r'iyy="[^"]*"', 'iyy="-1"', r"link1'>: <inertia> is not positive semi-definite "
                                 r"\(principal moment -1 kg m\^2 < 0\)"),
    (r'<mass value="[^"]*"/>', '<mass value="-2"/>', r"link1'>: <inertial> needs <mass"),
    (r'axis xyz="0 -1 0"', 'axis xyz="0 0 0"', r"<joint name='joint1'>: <axis xyz='0 0 0'> "
                                               r"must be three finite numbers, not all zero"),
    (r'axis xyz="0 -1 0"', 'axis xyz="0 nan 1"', r"<axis xyz='0 nan 1'>"),
    (r'type="revolute"', 'type="prismatic"', r"<joint name='joint1' type='prismatic'>: "
                                             r"prismatic joints are not supported"),
])
def test_bad_urdf_values_exit_2_one_line(capsys, tmp_path, pattern, repl, needle):
    path = _edited_urdf(tmp_path, pattern, repl, count=1)
    err = _one_line_exit_2(capsys, ["arm", "info", "--robot", str(path), *_KB], needle)
    assert "arm.urdf" in err
    with pytest.raises(InvalidParameterError):
        ElasticJointArm.from_robot(str(path), K=[200, 100], B=[0.05, 0.02])


def test_massless_arm_is_refused_as_not_positive_definite(capsys, tmp_path):
    text = Planar2Links().to_urdf()
    text = re.sub(r'<mass value="[^"]*"/>', '<mass value="0"/>', text)
    text = re.sub(r'(i[xyz]{2})="[^"]*"', r'\1="0"', text)
    path = tmp_path / "arm.urdf"
    path.write_text(text)
    _one_line_exit_2(capsys, ["arm", "info", "--robot", str(path), *_KB],
                     r"mass matrix M\(q\) is not positive definite .* joint 'joint1' moves no "
                     r"mass")


def test_last_link_massless_names_joint2(tmp_path):
    text = Planar2Links().to_urdf()
    # link2's inertial: zero mass and inertia (the second <inertial> of the file)
    head, tail = text.split('<link name="link2">')
    tail = re.sub(r'<mass value="[^"]*"/>', '<mass value="0"/>', tail, count=1)
    tail = re.sub(r'(i[xyz]{2})="[^"]*"', r'\1="0"', tail)
    path = tmp_path / "arm.urdf"
    path.write_text(head + '<link name="link2">' + tail)
    with pytest.raises(InvalidParameterError, match="joint 'joint2' moves no mass"):
        ElasticJointArm.from_robot(str(path), K=[200, 100], B=[0.05, 0.02])


def test_pinocchio_complaints_are_not_spilled(capfd, tmp_path):
    # an inertia attribute urdfdom cannot parse as a double reaches our check first, and the
    # C++ parser prints nothing to the process's stderr
    path = _edited_urdf(tmp_path, r'iyy="[^"]*"', 'iyy="1e999"', count=1)
    try:
        rc = main(["arm", "info", "--robot", str(path), *_KB])
    except SystemExit as exc:
        rc = exc.code
    out, err = capfd.readouterr()
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "link.cpp" not in err


# ----------------------------------------------------------------------------------- files
@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this platform")
@pytest.mark.parametrize("where", ["robot", "config"])
def test_fifo_is_refused_without_blocking(capsys, tmp_path, where):
    fifo = tmp_path / ("pipe.urdf" if where == "robot" else "pipe.toml")
    os.mkfifo(fifo)
    argv = (["arm", "info", "--robot", str(fifo), *_KB] if where == "robot"
            else ["arm", "track", "--config", str(fifo), "--goal", "1", "1"])
    _one_line_exit_2(capsys, argv, "is not a regular file")


def test_folder_and_missing_file(capsys, tmp_path):
    folder = tmp_path / "dir.urdf"
    folder.mkdir()
    _one_line_exit_2(capsys, ["arm", "info", "--robot", str(folder), *_KB], "is a folder")
    _one_line_exit_2(capsys, ["arm", "info", "--robot", str(tmp_path / "none.urdf"), *_KB],
                     "file not found")


@pytest.mark.parametrize("suffix", ["urdf", "toml"])
def test_non_utf8_file(capsys, tmp_path, suffix):
    path = tmp_path / f"latin.{suffix}"
    path.write_bytes(b'<robot name="r">\xff</robot>' if suffix == "urdf" else b'robot = "\xe9"')
    _one_line_exit_2(capsys, ["arm", "info", "--robot", str(path), *_KB],
                     r"is not UTF-8 text \(byte 0x(ff|e9) at offset \d+\)")


@pytest.mark.parametrize("body", ['robot = "self.toml"\n', 'robot = "other.toml"\n',
                                  'robot = "two.urdf"\n'])
def test_robot_toml_cannot_name_an_arm_file(capsys, tmp_path, body):
    (tmp_path / "other.toml").write_text('robot = "self.toml"\n')
    path = tmp_path / "self.toml"
    path.write_text(body)
    _one_line_exit_2(capsys, ["arm", "info", "--robot", str(path)],
                     r"is not a built-in robot \(planar2, ur5, panda\).*cannot name another")


def test_robot_toml_value_types(tmp_path):
    path = tmp_path / "arm.toml"
    path.write_text("robot = 5\n")
    with pytest.raises(InvalidParameterError, match="robot must be a string, got 5"):
        ElasticJointArm.from_toml(path)


# ------------------------------------------------------------------------------ --config
@pytest.mark.parametrize("body,needle", [
    ("goal_deg = [true, false]\n", r"goal_deg \(each value\) must be a finite number, got True"),
    ('goal_deg = [10, 20]\ntf = "1.5"\n', r"tf must be a number > 0, got '1.5'"),
    ("goal_deg = [10, 20]\ntf = true\n", r"tf must be a number > 0, got True"),
    ("goal_deg = [10, 20]\ntf = -1\n", r"tf must be a number > 0, got -1"),
    ("goal_deg = [10, 20]\ntf = [1, 2]\n", r"tf must be a number > 0, got the list"),
    ('goal_deg = [10, 20]\ncontroller = 3\n', r"controller must be a string, got 3"),
    ('goal_deg = [10, 20]\ncontroller = "lqr"\n', r"controller = 'lqr' is not one of"),
    ('goal_deg = ["10", 20]\n', r"goal_deg \(each value\) must be a finite number, got '10'"),
    ('goal_deg = [10, 20]\ntorque_limit = [1, false]\n', r"torque_limit \(each value\)"),
])
def test_track_config_wrong_types_are_not_coerced(capsys, tmp_path, body, needle):
    cfg = tmp_path / "c.toml"
    cfg.write_text(body)
    _one_line_exit_2(capsys, ["arm", "track", "--config", str(cfg)], needle)


@pytest.mark.parametrize("body,needle", [
    ("goal_deg = [10, 20]\nseed = 1.5\n", r"seed must be an integer >= 0, got 1.5"),
    ("goal_deg = [10, 20]\nseed = true\n", r"seed must be an integer >= 0, got True"),
    ("goal_deg = [10, 20]\nstiffness_band = [0.9]\n", r"stiffness_band must be a list of two"),
    ("goal_deg = [10, 20]\nplan = [1]\n", r"plan \(each value\) must be a string"),
])
def test_compare_config_wrong_types(capsys, tmp_path, body, needle):
    cfg = tmp_path / "c.toml"
    cfg.write_text(body)
    _one_line_exit_2(capsys, ["arm", "compare", "--config", str(cfg)], needle)


def test_explicit_robot_beats_the_config_file(capsys, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('robot = "ur5"\ngoal_deg = [10, 20]\ntf = 0.3\nduration = 0.4\n'
                   'controller = "pd-feedforward"\n')
    rc, out, err = _run(capsys, "arm", "track", "--config", str(cfg), "--robot", "planar2",
                        "--json")
    assert rc == 0, err
    data = json.loads(out)
    assert data["robot"] == "planar2" and data["joints"] == 2
    # without the option the file's robot applies (6 joints: the 2 goal angles are refused)
    _one_line_exit_2(capsys, ["arm", "track", "--config", str(cfg)],
                     "--goal has 2 values, expected 6")


def test_config_values_are_used_as_numbers(capsys, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("goal_deg = [10, -5]\ntf = 1\nduration = 1.2\n"
                   'controller = "PD-Feedforward"\n')
    rc, out, err = _run(capsys, "arm", "track", "--config", str(cfg), "--json")
    assert rc == 0, err
    data = json.loads(out)
    assert data["tf_s"] == 1.0 and data["controller"] == "pd-feedforward"
    assert np.isfinite(data["residual_vibration_rad"])


def test_shipped_robots_pass_the_checks():
    for robot in ("ur5", "panda"):
        arm = ElasticJointArm.from_robot(robot)
        assert arm.links.lower_limits.shape == (arm.n_joints,)
    assert (robot_data_dir() / "planar2.urdf").is_file()
