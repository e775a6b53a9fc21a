"""Sweeps of ``arm track`` (issue 13 item 3: "over any option of track and arm track").

The rows of an ``arm-track`` sweep must be the runs ``flexjoint arm track`` makes with the same
options, reduced by ``simulate(..., reduce=...)``: equal to ``reduce_result`` of the run
:func:`track_arm` simulates with full histories (and to the residual and peak torque recomputed
here from those histories); the perturbed-arm options must reach the plant (and, with
``model.nominal``, not the controller); a runaway is a diverged row with the driver's message
and nan metrics; bad designs are refused before any run.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import flexjoint.cli as cli
from flexjoint import InvalidParameterError
from flexjoint.analysis.arm_tracking import track_arm
from flexjoint.models.arm import ElasticJointArm, perturbed_arm
from flexjoint.simulation.reduce import METRICS, Reduce, reduce_result
from flexjoint.simulation.result import Status
from flexjoint.studies.arm_sweep import ARM_METRIC_COLUMNS
from flexjoint.studies.runner import run_chunked
from flexjoint.studies.sweep import SweepTask, design_from_strings, sweep_summary

MOVE = ["move.goal_deg.1=40", "move.goal_deg.2=-20", "move.tf=1.0",
        "simulation.duration=2.0"]
#: the same move in the command line's sweep keys
MOVE_CLI = ["goal.1=40", "goal.2=-20", "tf=1.0", "duration=2.0"]


REL = 1e-12          # the same run on the same integrator: equal to rounding
PLANAR2 = ElasticJointArm.from_robot("planar2")


def _reduced(res, tf=1.0, tol=1e-3):
    return reduce_result(res, Reduce(tol=tol, t_f=tf))


def _table(grid, settings=MOVE, chunk_size=10):
    d = design_from_strings(grid, [], settings, command="arm-track")
    return d, run_chunked(SweepTask(d), d.n_runs, chunk_size=chunk_size, seed=0).data


@pytest.mark.parametrize("kind", ["fixed-time", "pd-gravity", "pd-feedforward"])
def test_arm_sweep_rows_equal_arm_track_runs(kind):
    """Each row = reduce_result of the run track_arm simulates with the same options (every
    metric, rel 1e-12), and its residual (deflection E = q - theta after t_f, largest joint)
    and peak torque recomputed from those histories."""
    _d, table = _table(["move.plan=flat9,quintic"], [*MOVE, f"controller.kind={kind}"])
    assert list(table["status"]) == [0, 0] and not table["diverged"].any()
    for j, plan in enumerate(("flat9", "quintic")):
        res, m = track_arm(PLANAR2, np.radians([40.0, -20.0]), tf=1.0, duration=2.0,
                           plan=plan, controller=kind)
        assert m["success"]
        want = _reduced(res)
        for k in METRICS:
            np.testing.assert_allclose(table[k][j], want[k], rtol=REL, atol=1e-18, err_msg=k)
        n = 2
        E = res.x[:, :n] - res.x[:, 2 * n:3 * n]
        after = E[res.t >= 1.0]
        assert table["residual_rad"][j] == pytest.approx(
            np.max(0.5 * (after.max(axis=0) - after.min(axis=0))), rel=REL)
        assert table["peak_torque_Nm"][j] == pytest.approx(
            np.abs(res.per_joint("tau")).max(), rel=REL)


def test_perturbation_reaches_the_plant_and_model_nominal_only_the_plant():
    """``arm.stiffness_scale`` changes the simulated arm: the rows equal track_arm on
    perturbed_arm(...) with the controller knowing it (default) or not (model.nominal)."""
    goal = np.radians([40.0, -20.0])
    tables = {}
    for mn in (False, True):
        _d, table = _table(["arm.stiffness_scale=0.95,1.05"],
                           [*MOVE, f"model.nominal={str(mn).lower()}"])
        tables[mn] = table
        for j, k in enumerate((0.95, 1.05)):
            arm = perturbed_arm(PLANAR2, stiffness_scale=k)
            res, _m = track_arm(arm, goal, tf=1.0, duration=2.0,
                                model=PLANAR2 if mn else None)
            assert table["residual_rad"][j] == pytest.approx(
                float(_reduced(res)["residual_rad"]), rel=REL)
    # a 5 % model error leaves a larger tracking error than the exact model: the two
    # readings are really different runs
    assert np.all(tables[True]["max_error_rad"] > 10 * tables[False]["max_error_rad"])


def test_runaway_is_a_diverged_row_with_the_drivers_message():
    """planar2, joint stiffness x 0.9 with the nominal model, fixed-time law, goal (60, -30)
    deg: the loop runs away; its row is diverged (status DIVERGED) with the driver's message
    naming the joint and the time, and nan metrics (never a residual); the x 1.0 row is not."""
    move = ["move.goal_deg.1=60", "move.goal_deg.2=-30", "controller.kind=fixed-time",
            "model.nominal=true"]
    d, table = _table(["arm.stiffness_scale=0.9,1.0"], move)
    assert list(table["diverged"]) == [True, False]
    assert list(table["status"]) == [int(Status.DIVERGED), 0]
    msg = table["message"][0]
    assert "diverged" in msg and "joint 1" in msg and "t=" in msg, msg
    assert table["message"][1] == "" and table["fallback"][0] == ""
    for k in METRICS:
        assert np.isnan(table[k][0]), k
    assert np.isfinite(table["residual_rad"][1])
    # the same run alone (track_arm, full histories) reports the same runaway
    arm = perturbed_arm(PLANAR2, stiffness_scale=0.9)
    _res, m = track_arm(arm, np.radians([60.0, -30.0]), controller="fixed-time",
                        model=PLANAR2, duration=3.0)
    assert m["diverged"] and m["residual_vibration_rad"] is None and msg == m["message"]
    s = sweep_summary(d, table)
    assert s["diverged"] == 1 and s["best_residual_run"]["run"] == 1


def test_arm_sweep_summary_names_the_best_run():
    d, table = _table(["controller.kind=fixed-time,pd-gravity"])
    s = sweep_summary(d, table)
    assert s["n_runs"] == 2 and s["diverged"] == 0
    best = s["best_residual_run"]
    i = int(np.argmin(table["residual_rad"]))
    assert best["run"] == i and best["residual_rad"] == table["residual_rad"][i]
    assert best["controller.kind"] == ("fixed-time", "pd-gravity")[i]


@pytest.mark.slow
def test_arm_sweep_cli_writes_parquet_and_figures(tmp_path, capsys):
    pd = pytest.importorskip("pandas")
    out = tmp_path / "asw"
    argv = ["sweep", "--command", "arm-track", *sum((["--set", s] for s in MOVE_CLI), []),
            "--grid", "payload-scale=1:1.5:2", "--grid", "controller=fixed-time,"
            "pd-gravity", "--out", str(out), "--quiet"]
    assert cli.main(argv) == 0
    df = pd.read_parquet(out / "runs.parquet")
    assert len(df) == 4 and set(df["controller.kind"]) == {"fixed-time", "pd-gravity"}
    assert set(df["arm.payload_scale"]) == {1.0, 1.5}
    assert (df["residual_rad"] > 0).all() and (df["status"] == 0).all()
    assert list(df.columns[-len(ARM_METRIC_COLUMNS):]) == list(ARM_METRIC_COLUMNS)
    for m in ("residual_rad", "peak_torque_Nm"):
        assert (out / f"sweep_{m}.png").stat().st_size > 10_000
    summary = json.loads((out / "summary.json").read_text())
    assert summary["design"]["command"] == "arm-track"
    capsys.readouterr()
    assert cli.main([*argv, "--resume"]) == 0            # nothing recomputed, same table
    assert pd.read_parquet(out / "runs.parquet").equals(df)


def test_arm_sweep_config_file_end_to_end(tmp_path, capsys):
    """``flexjoint sweep --command arm-track --config FILE`` of an ``arm track`` config."""
    pd = pytest.importorskip("pandas")
    cfg = tmp_path / "arm.toml"
    cfg.write_text('robot = "planar2"\ngoal_deg = [40.0, -20.0]\ntf = 1.0\nduration = 2.0\n'
                   'controller = "pd-gravity"\n')
    out = tmp_path / "asw"
    argv = ["sweep", "--command", "arm-track", "--config", str(cfg), "--grid",
            "stiffness-scale=0.95,1.05", "--out", str(out), "--quiet"]
    assert cli.main(argv) == 0, capsys.readouterr().err
    df = pd.read_parquet(out / "runs.parquet")
    assert list(df["arm.stiffness_scale"]) == [0.95, 1.05] and (df["status"] == 0).all()
    for j, k in enumerate((0.95, 1.05)):
        res, _m = track_arm(perturbed_arm(PLANAR2, stiffness_scale=k),
                            np.radians([40.0, -20.0]), tf=1.0, duration=2.0,
                            controller="pd-gravity", x0="rest_at_zero")   # --x0 default
        assert df["residual_rad"][j] == pytest.approx(float(_reduced(res)["residual_rad"]),
                                                      rel=REL)


def test_arm_sweep_list_options(capsys):
    assert cli.main(["sweep", "--command", "arm-track", "--list-options", "--json"]) == 0
    opts = json.loads(capsys.readouterr().out)
    assert opts["robot"]["choices"] == ["planar2", "ur5", "panda"]
    assert "goal.7" in opts and opts["tf"]["default"] == 1.5 and opts["x0"]["default"] == \
        "rest-at-zero"
    assert "K" not in opts and "plant.K" not in opts


@pytest.mark.parametrize(("argv", "needle"), [
    (["--grid", "stiffness-scale=0.8,1.2"], "the move is empty"),
    (["--set", "goal.3=10", "--grid", "tf=1,2"], "planar2 has 2 joints"),
    (["--set", "goal.1=10", "--grid", "tf=1,3"], "duration > tf"),
    (["--set", "goal.1=10", "--grid", "damping=0,0.1"], "needs damping=0"),
    (["--set", "goal.1=10", "--grid", "bogus=1,2"], "unknown key"),
    (["--set", "goal.1=10", "--grid", "controller=pid"], "must be one of"),
    (["--set", "goal.1=10", "--grid", "payload-scale=-1,1"], "must be > 0"),
    (["--set", "goal.1=10", "--grid", "sample-time=1e-3,9"],
     "sample-time must be <= duration"),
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
