"""Sweeps of ``arm track`` (issue 13 item 3: "over any option of track and arm track").

The rows of an ``arm-track`` sweep must be the runs ``flexjoint arm track`` makes with the same
options (the CLI computes them through the same library call, but is driven here through its own
argument parsing and robot loading), the perturbed-arm options must reach the plant (and, with
``model.nominal``, not the controller), and bad designs are refused before any run.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import flexjoint.cli as cli
from flexjoint import InvalidParameterError
from flexjoint.analysis.arm_tracking import track_arm
from flexjoint.models.arm import ElasticJointArm, perturbed_arm
from flexjoint.studies.runner import run_chunked
from flexjoint.studies.sweep import SweepTask, design_from_strings, sweep_summary

MOVE = ["goal.1=40", "goal.2=-20", "tf=1.0",
        "duration=2.0"]


def _table(grid, settings=MOVE, chunk_size=10):
    from flexjoint.cli.sweep import _study_spec  # the command line's keys -> the study's

    d = design_from_strings([_study_spec(g, "arm-track", "--grid") for g in grid], [],
                            [_study_spec(s, "arm-track", "--set") for s in settings],
                            command="arm-track",
                            base={"simulation.initial_condition": "rest_at_zero"})  # --x0
    return d, run_chunked(SweepTask(d), d.n_runs, chunk_size=chunk_size, seed=0).data


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["fixed-time", "pd-gravity", "pd-feedforward"])
def test_arm_sweep_rows_equal_arm_track_runs(kind, capsys):
    """Each row = ``flexjoint arm track`` with the same options (residual, peak torque)."""
    _d, table = _table(["plan=flat9,quintic"], [*MOVE, f"controller={kind}"])
    for j, plan in enumerate(("flat9", "quintic")):
        argv = ["arm", "track", "--robot", "planar2", "--goal", "40", "-20", "--tf", "1.0",
                "--duration", "2.0", "--plan", plan, "--controller", kind, "--json"]
        assert cli.main(argv) == 0
        ref = json.loads(capsys.readouterr().out)
        assert table["residual_vibration_rad"][j] == pytest.approx(
            ref["residual_vibration_rad"], rel=1e-12, abs=1e-18)
        assert table["peak_motor_torque_Nm"][j] == pytest.approx(
            max(ref["peak_motor_torque_Nm"]), rel=1e-12)
        conv = ref["convergence_time_s"]
        want = np.nan if any(c is None for c in conv) else max(conv)
        np.testing.assert_equal(table["convergence_time_s"][j], want)
    assert not table["diverged"].any()


def test_perturbation_reaches_the_plant_and_model_nominal_only_the_plant():
    """``arm.stiffness_scale`` changes the simulated arm: the rows equal track_arm on
    perturbed_arm(...) with the controller knowing it (default) or not (model.nominal)."""
    nominal = ElasticJointArm.from_robot("planar2")
    goal = np.radians([40.0, -20.0])
    for mn in (False, True):
        _d, table = _table(["stiffness-scale=0.95,1.05"],
                           [*MOVE, f"nominal-model={str(mn).lower()}"])
        for j, k in enumerate((0.95, 1.05)):
            arm = perturbed_arm(nominal, stiffness_scale=k)
            _res, m = track_arm(arm, goal, tf=1.0, duration=2.0, x0="rest_at_zero",
                                model=nominal if mn else None)
            assert table["residual_vibration_rad"][j] == m["residual_vibration_rad"]
    # the exact feed-forward of the true arm leaves only the 2 kHz controller's hold residual
    # (the default pd-feedforward loop: ~1e-6 rad; 5e-11 in continuous time); a 5 % model
    # error leaves much more: the two readings are really different runs
    _d, own = _table(["stiffness-scale=0.95,1.05"], MOVE)
    _d, mis = _table(["stiffness-scale=0.95,1.05"], [*MOVE, "nominal-model=true"])
    assert np.all(own["residual_vibration_rad"] < 1e-5)
    assert np.all(mis["residual_vibration_rad"] > 10 * own["residual_vibration_rad"])


def test_arm_sweep_summary_names_the_best_run():
    d, table = _table(["controller=fixed-time,pd-gravity"])
    s = sweep_summary(d, table)
    assert s["n_runs"] == 2 and s["diverged"] == 0
    best = s["best_residual_run"]
    i = int(np.argmin(table["residual_vibration_rad"]))
    assert best["run"] == i and best["residual_vibration_rad"] == table[
        "residual_vibration_rad"][i]
    assert best["controller.kind"] == ("fixed-time", "pd-gravity")[i]


@pytest.mark.slow
def test_arm_sweep_cli_writes_parquet_and_figures(tmp_path, capsys):
    pd = pytest.importorskip("pandas")
    out = tmp_path / "asw"
    argv = ["sweep", "--command", "arm-track", *sum((["--set", s] for s in MOVE), []),
            "--grid", "payload-scale=1:1.5:2", "--grid", "controller=fixed-time,"
            "pd-gravity", "--out", str(out), "--quiet"]
    assert cli.main(argv) == 0
    df = pd.read_parquet(out / "runs.parquet")
    assert len(df) == 4 and set(df["controller.kind"]) == {"fixed-time", "pd-gravity"}
    assert set(df["arm.payload_scale"]) == {1.0, 1.5}
    assert (df["residual_vibration_rad"] > 0).all()
    for m in ("residual_vibration_rad", "peak_motor_torque_Nm"):
        assert (out / f"sweep_{m}.png").stat().st_size > 10_000
    summary = json.loads((out / "summary.json").read_text())
    assert summary["design"]["command"] == "arm-track"
    capsys.readouterr()
    assert cli.main([*argv, "--resume"]) == 0            # nothing recomputed, same table
    assert pd.read_parquet(out / "runs.parquet").equals(df)


def test_arm_sweep_list_options(capsys):
    assert cli.main(["sweep", "--command", "arm-track", "--list-options", "--json"]) == 0
    opts = json.loads(capsys.readouterr().out)
    assert opts["robot"]["choices"] == ["planar2", "ur5", "panda"]
    assert "goal.7" in opts and opts["tf"]["default"] == 1.5
    assert "K" not in opts and opts["x0"]["choices"] == ["on-reference", "rest-at-zero"]


@pytest.mark.parametrize(("argv", "needle"), [
    (["--grid", "stiffness-scale=0.8,1.2"], "the move is empty"),
    (["--set", "goal.3=10", "--grid", "tf=1,2"], "planar2 has 2 joints"),
    (["--set", "goal.1=10", "--grid", "tf=1,3"], "duration > tf"),
    (["--set", "goal.1=10", "--grid", "damping=0,0.1"], "needs damping=0"),
    (["--set", "goal.1=10", "--grid", "bogus=1,2"], "unknown key"),
    (["--set", "goal.1=10", "--grid", "controller=pid"], "must be one of"),
    (["--set", "goal.1=10", "--grid", "payload-scale=-1,1"], "must be > 0"),
])
def test_arm_sweep_bad_input_is_one_line_exit_2(argv, needle, capsys):
    rc = cli.main(["sweep", "--command", "arm-track", *argv, "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and needle in err and len(err.strip().splitlines()) == 1, err


def test_track_arm_validates_its_arguments():
    arm = ElasticJointArm.from_robot("planar2")
    with pytest.raises(InvalidParameterError, match="expected 2"):
        track_arm(arm, [0.1, 0.2, 0.3])
    with pytest.raises(InvalidParameterError, match="duration must be > tf"):
        track_arm(arm, [0.1, 0.2], tf=2.0, duration=1.0)
    with pytest.raises(InvalidParameterError, match="controller must be one of"):
        track_arm(arm, [0.1, 0.2], controller="pid")
    with pytest.raises(InvalidParameterError, match="zero joint damping"):
        track_arm(arm.replace(D=np.array([0.1, 0.1])), [0.1, 0.2])
