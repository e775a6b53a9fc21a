"""Sweeps of ``track`` through the one door (issue 22 items 1, 2, 4).

A row is one ``flexjoint.simulate(..., reduce=...)`` run: its metrics must equal those of the
same run simulated alone with full histories (``reduce_result``, and the residual and peak
torque recomputed here from the histories), a run that ran away is a ``diverged`` row with
the driver's message and nan metrics (never a number), and ``flexjoint sweep --config FILE``
runs end to end.
"""

from __future__ import annotations

import json
import math
import re
import warnings

import numpy as np
import pytest

import flexjoint as fj
import flexjoint.cli as cli
from flexjoint.simulation.reduce import METRICS, Reduce, reduce_result
from flexjoint.simulation.result import Status
from flexjoint.studies.runner import run_chunked
from flexjoint.studies.sweep import (
    METRIC_COLUMNS,
    SWEEP_OPTIONS,
    SweepTask,
    design_from_strings,
    sweep_summary,
)

P = fj.JointParams.paper()
REL = 1e-12          # the same run on the same integrator: equal to rounding
_REF = fj.HOTP(4.2146e-3, 2.928, math.radians(5.0), math.radians(45.0))


def _law(fe1):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", fj.DoubtfulSettingWarning)
        return fj.FixedTimeNTSMC(fe1=fe1)


def _table(grid, settings=(), chunk_size=10):
    d = design_from_strings(grid, [], settings)
    return d, run_chunked(SweepTask(d), d.n_runs, chunk_size=chunk_size, seed=0).data


def _alone(kind, gains, *, K=100.0, sample_time=5e-4, solver="auto", dt=5e-4,
           initial_condition="on_reference"):
    """The run of a row simulated alone, full histories (as ``flexjoint track`` builds it)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", fj.DoubtfulSettingWarning)
        ctrl = (fj.FixedTimeNTSMC(sample_time=sample_time, **gains) if kind == "fixed-time"
                else fj.FiniteTimeNTSMC(sample_time=sample_time, **gains))
    ref = fj.HOTP(4.2146e-3, 2.928, math.radians(5.0), math.radians(45.0))
    return fj.simulate(P.replace(K=K), ctrl, ref, (0.0, 6.0), dt=dt, solver=solver,
                       initial_condition=initial_condition, on_failure="flag")


def _when(message: str) -> str:
    """The failure time a driver message names (``... at t=2.6 s``)."""
    m = re.search(r"at t=([0-9.eE+-]+) s", message)
    assert m, message
    return m.group(1)


def test_sweep_defaults_are_track_defaults():
    from flexjoint.config import default_value
    from flexjoint.control import FiniteTimeNTSMC, FixedTimeNTSMC

    for name in ("K", "J_m", "J_l", "Mgl"):
        assert SWEEP_OPTIONS[f"plant.{name}"].default == getattr(P, name)
    ft, fin = FixedTimeNTSMC.__dataclass_fields__, FiniteTimeNTSMC.__dataclass_fields__
    assert SWEEP_OPTIONS["controller.Ts"].default == ft["T_s"].default
    assert SWEEP_OPTIONS["controller.Te"].default == ft["T_e"].default
    assert SWEEP_OPTIONS["controller.omega_sgn"].default == fin["omega"].default
    # the controller model: the controller's own sample time, track's default (2 kHz)
    assert SWEEP_OPTIONS["controller.sample_time"].default == default_value(
        "track", "controller", "sample_time") == 5e-4
    assert SWEEP_OPTIONS["simulation.method"].default == "auto"
    assert "rk4-zoh-compiled" not in SWEEP_OPTIONS["simulation.method"].choices
    for key in ("dt", "duration"):
        assert SWEEP_OPTIONS[f"simulation.{key}"].default == default_value(
            "track", "simulation", key)
    assert METRIC_COLUMNS == (*METRICS, "diverged", "status", "fallback", "message")


@pytest.mark.parametrize(("kind", "key", "values", "gain"), [
    ("fixed-time", "controller.Ts", (1.5, 2.0), "T_s"),
    ("finite-time", "controller.q1", (60.0, 70.0), "q1"),
])
def test_sweep_rows_equal_the_reduced_run_alone(kind, key, values, gain):
    """Each row's metrics == reduce_result of the same run simulated alone with full
    histories (rel 1e-12), and its residual and peak torque == those recomputed here from
    the histories (E = q - theta on the sample instants t >= t_f; max |tau|)."""
    d, table = _table([f"{key}={values[0]:g},{values[1]:g}"],
                      [f"controller.kind={kind}", "plant.K=100",
                       "simulation.initial_condition=on_reference"])
    assert not table["diverged"].any() and (table["status"] == 0).all()
    assert list(table["fallback"]) == ["", ""] and list(table["message"]) == ["", ""]
    for j, v in enumerate(values):
        res = _alone(kind, {gain: v})
        assert res.metadata["integrator"] == "rk4-zoh-compiled"      # the sampled loop
        want = reduce_result(res, Reduce(tol=1e-3))
        for k in METRICS:
            if np.isnan(want[k]):
                assert np.isnan(table[k][j]), k
            else:
                assert table[k][j] == pytest.approx(float(want[k]), rel=REL, abs=1e-15), k
        # independent of reduce.py: the definitions of METRICS.md on the histories
        E = res.x[:, 0] - res.x[:, 2]
        after = E[res.t >= 2.928]
        assert table["residual_rad"][j] == pytest.approx(
            0.5 * (after.max() - after.min()), rel=REL)
        assert table["peak_torque_Nm"][j] == pytest.approx(np.abs(res.tau).max(), rel=REL)
        assert table["max_error_rad"][j] == pytest.approx(np.abs(res.e1).max(), rel=REL)
    summary = sweep_summary(d, table)
    assert summary["diverged"] == summary["failed"] == summary["fallback"] == 0
    how = summary["integrators"][f"auto/{kind}/0.0005 s"]       # describe_simulation's
    assert how["solver"] == "rk4-zoh-compiled" and how["sample_time_s"] == 5e-4


def test_a_group_reduced_row_by_row_in_the_kernel_equals_the_driver_reduced_batch(
        monkeypatch):
    """Several laws on one plant: the reducing kernels take one law per batch, so the group
    runs row by row (reduced in the kernel, no histories); the table equals the batch reduced
    by the driver from full histories (rel 1e-10)."""
    from flexjoint.studies import sweep as sw

    grid, settings = ["controller.Ts=1.5,2", "controller.kind=fixed-time,finite-time"], [
        "simulation.duration=4"]
    calls = []
    real = sw._row_by_row
    monkeypatch.setattr(sw, "_row_by_row", lambda *a: calls.append(real(*a)) or calls[-1])
    _d, rows = _table(grid, settings)
    assert calls and all(calls)                       # every group went row by row
    monkeypatch.setattr(sw, "_row_by_row", lambda *a: False)
    _d, batch = _table(grid, settings)
    for k in METRICS:
        # row by row is the lockstep-lanes kernel (polynomial exp/log, <= 4 ulp), the batch
        # the scalar RK4 with libm: the finite-time law's chattering amplifies the rounding
        # (5e-12 relative measured on the residual)
        np.testing.assert_allclose(rows[k], batch[k], rtol=1e-10, atol=1e-15, err_msg=k)
    assert list(rows["status"]) == list(batch["status"]) == [0, 0, 0, 0]


def test_continuous_auto_sweep_equals_simulate_auto_alone():
    """controller.sample_time=0 with simulation.method=auto: the driver's continuous policy
    (dop853-compiled) on each run; rows == reduce_result of simulate(solver="auto") alone."""
    _d, table = _table(["plant.K=100,140"], ["controller.sample_time=0",
                                              "simulation.dt=1e-3",
                                              "simulation.initial_condition=rest_at_zero"])
    for j, K in enumerate((100.0, 140.0)):
        res = _alone("fixed-time", {}, K=K, sample_time=0.0, dt=1e-3,
                     initial_condition="rest_at_zero")
        assert res.metadata["integrator"] == "dop853-compiled"
        want = reduce_result(res, Reduce(tol=1e-3))
        for k in METRICS:
            np.testing.assert_allclose(table[k][j], want[k], rtol=REL, atol=1e-15)
        assert table["fallback"][j] == ("" if res.fallback is None else res.fallback)
    how = sweep_summary(_d, table)["integrators"]["auto/fixed-time/0 s"]
    assert how["solver"] == "dop853-compiled" and how["sample_time_s"] == 0.0
    assert "rk4-compiled" in how["fallback"]


def test_runaway_is_a_diverged_row_with_the_drivers_message():
    """A 20 Hz controller (sample_time 0.05 s) runs away on the paper's plant: its row is
    diverged with the driver's message and nan metrics; the 2 kHz row beside it is not.
    (Before the one door the row was diverged=True with nan metrics and no message.)"""
    d, table = _table(["controller.sample_time=0.0005,0.05"])
    assert list(table["diverged"]) == [False, True]
    assert table["status"][1] == int(Status.DIVERGED) and table["status"][0] == 0
    assert "diverged" in table["message"][1] and "t=" in table["message"][1]
    assert not table["message"][1].startswith("run ")      # the run's own, not a batch's
    assert table["message"][0] == ""
    for k in METRICS:
        assert np.isnan(table[k][1]), k
        assert np.isfinite(table[k][0]) or k == "convergence_time_s", k
    alone = _alone("fixed-time", {}, K=P.K, sample_time=0.05,
                   initial_condition="rest_at_zero")
    # the run alone with full histories: the same runaway, the driver's full message
    assert int(alone.status) == int(Status.DIVERGED)
    assert table["message"][1] == alone.message
    assert "the joint's" in alone.message and "envelope π rad" in alone.message
    summary = sweep_summary(d, table)
    assert summary["diverged"] == 1 and summary["metrics"]["residual_rad"]["n_valid"] == 1


def test_a_batch_of_runaways_gives_each_row_its_own_message():
    """Two diverging rows in one simulate call: each message is that run's (its time)."""
    _d, table = _table(["controller.Te=0.3,0.35"], ["controller.sample_time=0.05"])
    assert table["diverged"].all()
    for j, te in enumerate((0.3, 0.35)):
        alone = _alone("fixed-time", {"T_e": te}, K=P.K, sample_time=0.05,
                       initial_condition="rest_at_zero")
        assert not table["message"][j].startswith(("run ", "2 of 2"))
        assert table["message"][j] == alone.message
    assert _when(table["message"][0]) != _when(table["message"][1])   # at 2.6 s and 2 s


def test_laws_of_another_form_run_in_their_own_call():
    """controller.fe1 (a string of the law) varies: each form is its own simulate call, and
    each row equals its run alone."""
    _d, table = _table(["controller.fe1=c1,literal"], ["simulation.duration=3.5"])
    assert (table["status"] == 0).all()
    assert table["residual_rad"][0] != table["residual_rad"][1]
    for j, fe1 in enumerate(("c1", "literal")):
        full = fj.simulate(P, _law(fe1), _REF, (0.0, 3.5), dt=5e-4, on_failure="flag")
        assert table["residual_rad"][j] == pytest.approx(
            float(reduce_result(full)["residual_rad"]), rel=REL)


def test_row_columns_carry_the_drivers_fallback_per_run():
    """The plumbing of a fallback: the rows that the driver re-ran (fallback_runs) get its
    fallback text, the others an empty one; a failed row gets the message."""
    from types import SimpleNamespace

    from flexjoint.studies.sweep_spec import TEXT_WIDTH, reduced_rows

    res = SimpleNamespace(metrics={k: np.array([1.0, np.nan, 3.0]) for k in METRICS},
                          status=np.array([0, 2, 0]), fallback_runs=np.array([True, False,
                                                                               False]),
                          fallback="dop853-compiled stopped at t=1 s (adaptive step "
                                   "collapsed); re-run with rk4-compiled at dt 0.0005 s",
                          message="batch message",
                          messages=np.array(["ok", "run 1 diverged", "ok"], dtype=object))
    own = reduced_rows(res, 3, METRICS)          # each run's own message (no re-run)
    assert list(own["message"]) == ["", "run 1 diverged", ""]
    rows = reduced_rows(res, 3, METRICS,
                        alone=lambda i: SimpleNamespace(message=f"run {i} alone " + "x" * 300))
    assert list(rows["fallback"]) == [res.fallback, "", ""]
    assert list(rows["diverged"]) == [False, True, False]
    assert rows["message"][0] == "" and rows["message"][2] == ""
    assert rows["message"][1].startswith("run 1 alone") and len(rows["message"][1]) == TEXT_WIDTH
    assert rows["message"].dtype == rows["fallback"].dtype == np.dtype(f"<U{TEXT_WIDTH}")


def test_sweep_config_file_end_to_end(tmp_path, capsys):
    """``flexjoint sweep --config FILE`` of a track config: base values from the file, rows
    to Parquet with the status columns (issue 22: this path had no test)."""
    pd = pytest.importorskip("pandas")
    cfg = tmp_path / "track.toml"
    cfg.write_text('command = "track"\n[plant]\nK = 100.0\n[controller]\n'
                   'sample_time = 0.001\n[simulation]\nduration = 4.0\nx0 = "on-reference"\n')
    out = tmp_path / "sw"
    argv = ["sweep", "--config", str(cfg), "--grid", "Ts=1.5,2", "--out", str(out),
            "--quiet"]
    assert cli.main(argv) == 0, capsys.readouterr().err
    df = pd.read_parquet(out / "runs.parquet")
    assert list(df["controller.Ts"]) == [1.5, 2.0]
    assert list(df.columns) == ["run", "controller.Ts", *METRIC_COLUMNS]
    assert (df["status"] == 0).all() and (df["message"] == "").all()
    assert (df["fallback"] == "").all() and (df["residual_rad"] > 0).all()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["design"]["base"]["plant.K"] == 100.0
    assert summary["design"]["base"]["controller.sample_time"] == 0.001
    # the row is the file's run: K = 100, sampled at 1 kHz, 4 s, on the reference
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", fj.DoubtfulSettingWarning)
        ctrl = fj.FixedTimeNTSMC(T_s=1.5, sample_time=1e-3)
    ref = fj.HOTP(4.2146e-3, 2.928, math.radians(5.0), math.radians(45.0))
    res = fj.simulate(P.replace(K=100.0), ctrl, ref, (0.0, 4.0), dt=5e-4,
                      initial_condition="on_reference")
    assert df["residual_rad"][0] == pytest.approx(
        float(reduce_result(res)["residual_rad"]), rel=REL)


@pytest.mark.slow
def test_sweep_writes_parquet_one_row_per_run_and_figures(tmp_path, capsys):
    pd = pytest.importorskip("pandas")
    out = tmp_path / "sw"
    argv = ["sweep", "--grid", "Ts=0.8:2:3", "--grid", "K=100:140:2",
            "--random", "Jl=uniform:6:10", "--samples", "2", "--set",
            "dt=2e-3", "--chunk-size", "5", "--seed", "3", "--out", str(out),
            "--quiet"]
    assert cli.main(argv) == 0
    df = pd.read_parquet(out / "runs.parquet")
    assert len(df) == 12 and list(df["run"]) == list(range(12))
    assert set(df["controller.Ts"]) == {0.8, 1.4, 2.0} and set(df["plant.K"]) == {100.0, 140.0}
    assert df["plant.J_l"].between(6, 10).all() and df["plant.J_l"].nunique() == 12
    assert (df["residual_rad"] > 0).all() and (df["status"] == 0).all()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_runs"] == 12 and summary["design"]["samples"] == 2
    for m in ("residual_rad", "convergence_time_s"):
        assert (out / f"sweep_{m}.png").stat().st_size > 10_000
    # same seed in another folder: the same table; another seed: other J_l draws
    capsys.readouterr()
    assert cli.main([*argv[:-3], "--out", str(tmp_path / "again"), "--quiet"]) == 0
    again = pd.read_parquet(tmp_path / "again" / "runs.parquet")
    assert again.equals(df)
    assert cli.main([*argv[:-5], "--seed", "4", "--out", str(tmp_path / "s4"), "--quiet"]) == 0
    other = pd.read_parquet(tmp_path / "s4" / "runs.parquet")
    assert not np.array_equal(other["plant.J_l"], df["plant.J_l"])
    # rerun into the folder: refused (resume it instead), resume recomputes nothing
    capsys.readouterr()
    assert cli.main(argv) == 2
    assert "--resume" in capsys.readouterr().err
    assert cli.main([*argv, "--resume"]) == 0
    assert pd.read_parquet(out / "runs.parquet").equals(df)


@pytest.mark.parametrize(("argv", "needle"), [
    ([], "nothing to sweep"),
    (["--grid", "Q=1:2:3"], "unknown"),
    (["--grid", "K=1:2"], "LO:HI:N"),
    (["--grid", "K=-1:2:3"], "K must be > 0"),
    (["--grid", "K=1:2:x"], "must be an integer"),
    (["--grid", "controller=pid"], "must be one of"),
    (["--random", "Jl=uniform:-1:2"], "outside the valid range"),
    (["--random", "controller=uniform:0:1"], "only numeric options"),
    (["--grid", "Te=0.2:1.2:3"], "Ts > Te"),
    (["--grid", "duration=2:6:3"], "duration > tf"),
    (["--grid", "K=1,2", "--samples", "3"], "needs a --random axis"),
    (["--grid", "K=1,2", "--grid", "K=3,4"], "more than once"),
    (["--grid", "K=100,120", "--max-steps", "10"], "exceeds --max-steps"),
    (["--grid", "K"], "KEY=VALUES"),
    # the controller model: a continuous-loop solver needs a continuous controller
    (["--grid", "method=auto,dopri-compiled"], "sample-time=0"),
    (["--grid", "sample-time=0,1e-3", "--set", "method=rk4-zoh"],
     "rk4-zoh samples the controller"),
    (["--grid", "sample-time=1e-3,7"], "sample-time must be <= duration"),
    (["--grid", "sample-time=-1,1e-3"], "must be >= 0"),
    (["--grid", "method=rk4-zoh-compiled"], "must be one of"),
])
def test_sweep_bad_input_is_one_line_exit_2(argv, needle, capsys):
    rc = cli.main(["sweep", *argv, "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and needle in err and len(err.strip().splitlines()) == 1, err


def test_sweep_list_options(capsys):
    assert cli.main(["sweep", "--list-options", "--json"]) == 0
    opts = json.loads(capsys.readouterr().out)
    assert opts["Ts"]["default"] == 1.0 and "K" in opts
    assert opts["sample-time"]["default"] == 5e-4


def test_the_sweep_has_no_route_of_its_own_to_the_kernels():
    """No batch entry, private driver constant or metric code of its own in the sweeps."""
    import inspect

    from flexjoint.studies import arm_sweep, sweep

    for mod in (sweep, arm_sweep):
        src = inspect.getsource(mod)
        for needle in ("_compiled", "simulate_batch", "_AUTO_", "residual_vibration(",
                       "first_time_below", "track_arm("):
            assert needle not in src, (mod.__name__, needle)
