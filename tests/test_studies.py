"""Studies on the compiled batch path, executors, budgets and sweeps (issue 13 items 2-4)."""

from __future__ import annotations

import concurrent.futures as cf
import json
import math

import numpy as np
import pytest

import flexjoint as fj
import flexjoint.cli as cli
from flexjoint import InvalidParameterError
from flexjoint.studies.budget import (
    BudgetExceededError,
    check_budget,
    estimate_study,
    parse_bytes,
)
from flexjoint.studies.montecarlo import (
    MonteCarloConfig,
    MonteCarloTask,
    default_controllers,
    default_reference,
    run_montecarlo,
    sample_inputs,
    simulate_chunk_compiled,
    simulate_perturbed,
)
from flexjoint.studies.runner import run_chunked

P = fj.JointParams.paper()
SMALL = MonteCarloConfig(n_samples=12, chunk_size=4, dt=2e-3, t_end=4.0)


# ------------------------------------------------------------------ compiled chunk path
@pytest.mark.parametrize("x0", ["on_reference", "rest_at_zero"])
@pytest.mark.parametrize("name", ["fixed-time", "finite-time"])
def test_compiled_chunk_equals_the_simulate_path(name, x0):
    """The vectorised kernel call gives the numbers of one batched simulate() per chunk
    (independent path: JointParams/Disturbance objects, driver, SimulationResult)."""
    cfg = MonteCarloConfig(n_samples=10, dt=2e-3, t_end=4.0, x0=x0)
    inputs = sample_inputs(cfg, P, np.random.default_rng(3), 10)
    ctrl = default_controllers()[name]
    a = simulate_chunk_compiled(ctrl, P, default_reference(), cfg, inputs)
    b = simulate_perturbed(ctrl, P, default_reference(), cfg, inputs)
    for k in ("residual_rad", "convergence_time_s", "max_error_rad", "diverged"):
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    # the driver recomputes τ from the states with numpy: equal to rounding
    np.testing.assert_allclose(a["peak_torque_Nm"], b["peak_torque_Nm"], rtol=1e-12)


def test_compiled_chunk_flags_divergence_without_stale_rows():
    cfg = MonteCarloConfig(n_samples=3, dt=1e-2, t_end=4.0, step_amplitude=0.0)
    inputs = sample_inputs(cfg, P, np.random.default_rng(0), 3)
    inputs["K"] = np.array([120.0, 1e7, 120.0])        # stiff spring: RK4 at 10 ms diverges
    a = simulate_chunk_compiled(default_controllers()["fixed-time"], P, default_reference(),
                                cfg, inputs)
    assert a["diverged"].tolist() == [False, True, False]
    assert np.isnan(a["residual_rad"][1]) and np.isfinite(a["residual_rad"][[0, 2]]).all()


def test_unsupported_plan_takes_the_numpy_path_and_still_runs():
    from flexjoint.experiments.beyond import make_planner

    ref = make_planner("flatness", 3.0, P, math.radians(5), math.radians(45), rng=0)
    cfg = MonteCarloConfig(n_samples=2, chunk_size=2, dt=5e-3, t_end=4.0)
    res = run_montecarlo(cfg, reference=ref, seed=1,
                         controllers={"fixed-time": default_controllers()["fixed-time"]})
    assert np.isfinite(res.metric("fixed-time", "residual_rad")).all()


# ---------------------------------------------------------------------- executors
@pytest.mark.slow
def test_same_numbers_on_every_executor():
    ctrl = {"fixed-time": default_controllers()["fixed-time"]}
    local = run_montecarlo(SMALL, controllers=ctrl, seed=4)
    with cf.ThreadPoolExecutor(2) as ex:
        threads = run_montecarlo(SMALL, controllers=ctrl, seed=4, executor=ex)
    import multiprocessing

    # spawn: numba's OpenMP threads make fork() unsafe (Dask workers are spawned too)
    with cf.ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as ex:
        procs = run_montecarlo(SMALL, controllers=ctrl, seed=4, executor=ex, n_threads=1)
    for other in (threads, procs):
        assert sorted(other.samples) == sorted(local.samples)
        for k, v in local.samples.items():
            assert v.tobytes() == other.samples[k].tobytes(), k
        assert other.to_dict() == local.to_dict()


def test_streaming_in_chunk_order_and_bounded_columns():
    seen = []

    def task(chunk):
        return {"x": chunk.rng.normal(size=chunk.size), "i": np.arange(chunk.start, chunk.stop)}

    with cf.ThreadPoolExecutor(3) as ex:
        res = run_chunked(task, 50, chunk_size=7, seed=2, executor=ex,
                          on_chunk=lambda i, a: seen.append((i, a["i"][0])), keep=["i"])
    assert [i for i, _ in seen] == list(range(8))
    assert [s for _, s in seen] == list(range(0, 50, 7))
    assert sorted(res.data) == ["i"] and res.columns == ("i", "x")
    np.testing.assert_array_equal(res.data["i"], np.arange(50))


class _LosesChunks(cf.ThreadPoolExecutor):
    """A real thread pool whose first future of each chunk index in ``lose`` fails the way
    distributed's concurrent.futures bridge does when a worker is killed (a ValueError of the
    executor's own, not of the task)."""

    def __init__(self, lose):
        super().__init__(2)
        self.lose = set(lose)
        self.submitted = []

    def submit(self, fn, *args, **kw):
        i = args[2]                               # compute_chunk(fn, seed, index, ...)
        self.submitted.append(i)
        if i in self.lose:
            self.lose.discard(i)
            fut = cf.Future()
            fut.set_exception(ValueError("too many values to unpack (expected 3)"))
            return fut
        return super().submit(fn, *args, **kw)


def _rows(chunk):
    return {"x": chunk.rng.normal(size=chunk.size)}


def test_a_chunk_the_executor_loses_is_computed_again_to_the_same_numbers():
    ref = run_chunked(_rows, 30, chunk_size=7, seed=5)
    with _LosesChunks({1, 3}) as ex:
        res = run_chunked(_rows, 30, chunk_size=7, seed=5, executor=ex)
    assert sorted(ex.submitted) == [0, 1, 1, 2, 3, 3, 4]   # chunks 1 and 3 submitted twice
    assert res.data["x"].tobytes() == ref.data["x"].tobytes()


def test_a_chunk_that_fails_by_itself_is_not_retried():
    def task(chunk):
        if chunk.index == 2:
            raise InvalidParameterError("chunk 2 is bad")
        return _rows(chunk)

    with _LosesChunks(set()) as ex, pytest.raises(InvalidParameterError, match="chunk 2"):
        run_chunked(task, 30, chunk_size=7, seed=5, executor=ex)
    assert ex.submitted.count(2) == 1


def test_montecarlo_task_is_picklable():
    import pickle

    task = MonteCarloTask(SMALL, P, default_reference(), tuple(default_controllers().items()))
    back = pickle.loads(pickle.dumps(task))
    assert repr(back) == repr(task)     # trajectories compare by identity; their repr by value
    chunk_a = back(_chunk(0, 3))
    chunk_b = task(_chunk(0, 3))
    for k in chunk_a:
        assert chunk_a[k].tobytes() == chunk_b[k].tobytes(), k


def _chunk(start, stop):
    from flexjoint.studies.runner import Chunk, chunk_seed_sequence

    ss = chunk_seed_sequence(1, 0)
    return Chunk(0, start, stop, ss, np.random.default_rng(ss))


def test_run_chunked_rejects_a_non_executor():
    with pytest.raises(fj.InvalidTypeError, match="concurrent.futures.Executor"):
        run_chunked(lambda c: np.zeros(c.size), 2, chunk_size=1, seed=0, executor=object())


# ---------------------------------------------------------------------- budgets
def test_estimate_scales_with_chunk_not_samples():
    kw = dict(runs_per_sample=2, t_span_s=6.0, dt_s=1e-3, chunk_size=250, n_sines=17,
              kept_columns=10, input_columns=34)
    small = estimate_study(n_samples=1000, **kw)
    big = estimate_study(n_samples=100_000, **kw)
    assert big.total_steps == 100 * small.total_steps == 100_000 * 2 * 6000
    # memory: the chunk buffers are the same; only the kept metric columns grow (80 B/sample)
    assert big.memory_bytes - small.memory_bytes == 99_000 * 10 * 8
    assert big.memory_bytes < 2**30
    assert big.time_s == pytest.approx(100 * small.time_s)


def test_check_budget_names_estimate_and_option():
    est = estimate_study(n_samples=10**9, runs_per_sample=2, t_span_s=6.0, dt_s=1e-3,
                         chunk_size=250, n_sines=17)
    with pytest.raises(BudgetExceededError, match=r"exceeds --max-steps.*--samples"):
        check_budget(est, max_memory=2**40)
    with pytest.raises(BudgetExceededError, match=r"exceeds --max-memory 1 MB.*--chunk-size"):
        check_budget(est, max_memory=2**20, max_steps=10**20)


@pytest.mark.parametrize(("text", "value"), [("4GB", 4 * 2**30), ("512mb", 512 * 2**20),
                                             ("1.5G", int(1.5 * 2**30)), ("1000", 1000 * 2**20),
                                             ("1000B", 1000), (4096, 4096 * 2**20)])
def test_parse_bytes(text, value):
    assert parse_bytes(text) == value


@pytest.mark.parametrize("bad", ["", "4XB", "-1GB", "0", "nan", "GB"])
def test_parse_bytes_rejects(bad):
    with pytest.raises(InvalidParameterError, match="memory size"):
        parse_bytes(bad)


@pytest.mark.parametrize(("argv", "needle"), [
    (["--samples", "1000000000"], r"refusing to start: estimated .* exceeds .*--max-steps"),
    # the study kernels need no per-step buffer; the numpy path (flatness plan) does
    (["--samples", "3", "--dt", "1e-7", "--planner", "flatness"], r"exceeds --max-memory"),
    (["--samples", "100", "--max-memory", "10MB"], r"exceeds --max-memory 10 MB"),
    (["--samples", "100", "--max-steps", "1000"], r"exceeds --max-steps 1e\+03"),
    (["--max-memory", "lots"], r"memory size"),
    (["--workers", "2"], r"--workers and --scheduler apply to --executor dask"),
])
def test_montecarlo_refuses_beyond_budget_with_one_line(argv, needle, capsys, tmp_path):
    try:
        rc = cli.main(["montecarlo", *argv, "--out", str(tmp_path / "o")])
    except SystemExit as exc:      # --max-memory is read by the command-line parser
        rc = exc.code
    err = capsys.readouterr().err
    assert rc == 2, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    import re

    assert re.search(needle, err), err
    assert not (tmp_path / "o").exists()      # refused before anything was created


# ---------------------------------------------------------------------- sweep
def test_sweep_defaults_are_track_defaults():
    from flexjoint.control import FiniteTimeNTSMC, FixedTimeNTSMC
    from flexjoint.studies.sweep import SWEEP_OPTIONS

    for name in ("K", "J_m", "J_l", "Mgl"):
        assert SWEEP_OPTIONS[f"plant.{name}"].default == getattr(P, name)
    ft, fin = FixedTimeNTSMC.__dataclass_fields__, FiniteTimeNTSMC.__dataclass_fields__
    assert SWEEP_OPTIONS["controller.Ts"].default == ft["T_s"].default
    assert SWEEP_OPTIONS["controller.Te"].default == ft["T_e"].default
    assert SWEEP_OPTIONS["controller.omega_sgn"].default == fin["omega"].default
    parser = cli.build_parser()
    track = parser._subparsers._group_actions[0].choices["track"]
    defaults = {a.dest: a.default for a in track._actions}
    for key, dest in (("simulation.dt", "dt"), ("simulation.duration", "duration"),
                      ("trajectory.tf", "tf")):
        if defaults[dest] is not None:      # None: track resolves it from the config schema
            assert SWEEP_OPTIONS[key].default == defaults[dest], key


@pytest.mark.parametrize("kind", ["fixed-time", "finite-time"])
def test_sweep_rows_equal_track_runs(kind, capsys):
    """A sweep row is the run 'flexjoint track' makes with the same options (a gain of the
    chosen law varied: T_s for the fixed-time, q1 for the finite-time NTSMC)."""
    key, flag, values = (("Ts", "--Ts", (1.5, 2.0)) if kind == "fixed-time" else
                         ("q1", "--q1", (60.0, 70.0)))
    argv = ["sweep", "--grid", f"{key}={values[0]:g},{values[1]:g}", "--set",
            f"controller={kind}", "--set", "dt=1e-3", "--set",
            "x0=on-reference", "--set", "K=100", "--json",
            "--quiet"]
    assert cli.main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["n_runs"] == 2 and out["diverged"] == 0
    from flexjoint.cli.sweep import _study_spec  # the command line's keys -> the study's
    from flexjoint.studies.runner import run_chunked
    from flexjoint.studies.sweep import METRIC_COLUMNS, SweepTask, design_from_strings

    d = design_from_strings([_study_spec(argv[2], "track", "--grid")], [],
                            [_study_spec(t, "track", "--set") for t in argv[4:11:2]])
    table = run_chunked(SweepTask(d), d.n_runs, chunk_size=10, seed=0).data
    for j, v in enumerate(values):
        # the sweep's rk4-zoh-compiled samples the controller every dt: track at that rate
        tr = ["track", "--controller", kind, flag, repr(v), "--dt", "1e-3",
              "--sample-time", "1e-3", "--x0", "on-reference", "--json"]
        import tempfile
        from pathlib import Path

        with tempfile.TemporaryDirectory() as tmp:
            cfg = Path(tmp) / "p.toml"
            cfg.write_text('command = "track"\n[plant]\nK = 100.0\n')
            assert cli.main([*tr, "--config", str(cfg)]) == 0
        ref = json.loads(capsys.readouterr().out)
        for k in METRIC_COLUMNS[:-1]:
            want = ref[k]
            got = table[k][j]
            if want is None:
                assert np.isnan(got), k
            else:
                assert got == pytest.approx(want, rel=1e-9, abs=1e-15), k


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
    assert (df["residual_vibration_amplitude_rad"] > 0).all()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_runs"] == 12 and summary["design"]["samples"] == 2
    for m in ("residual_vibration_amplitude_rad", "convergence_time_s"):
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
])
def test_sweep_bad_input_is_one_line_exit_2(argv, needle, capsys):
    rc = cli.main(["sweep", *argv, "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and needle in err and len(err.strip().splitlines()) == 1, err


def test_sweep_list_options(capsys):
    assert cli.main(["sweep", "--list-options", "--json"]) == 0
    opts = json.loads(capsys.readouterr().out)
    assert opts["Ts"]["default"] == 1.0 and "K" in opts and opts["x0"]["default"] == "rest-at-zero"


def test_sweep_auto_method_is_simulate_auto(capsys):
    """simulation.method=auto: a fixed-time sweep row is simulate(solver="auto") of the run
    (dop853-compiled, rms5 norm, its tolerances; the batch kernel is the single run's code),
    and the summary records that choice."""
    import warnings

    from flexjoint.analysis.metrics import tracking_metrics
    from flexjoint.studies import sweep as sw

    d = sw.design_from_strings(["controller.Ts=1.5,2", "plant.K=100,140"], [],
                               ["controller.kind=fixed-time", "simulation.method=auto",
                                "simulation.dt=1e-3"])
    table = run_chunked(sw.SweepTask(d), d.n_runs, chunk_size=10, seed=0).data
    summary = sw.sweep_summary(d, table)
    assert summary["integrators"]["auto/fixed-time"]["solver"] == "dop853-compiled"
    assert summary["integrators"]["auto/fixed-time"]["error_norm"] == "rms5"
    assert summary["integrators"]["auto/fixed-time"]["sample_time_s"] == 0.0   # continuous
    for j, (ts, k) in enumerate([(1.5, 100.0), (1.5, 140.0), (2.0, 100.0), (2.0, 140.0)]):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", fj.DoubtfulSettingWarning)
            ctrl = fj.FixedTimeNTSMC(T_s=ts, sample_time=0.0)   # the sweep's auto: continuous
        p = P.replace(K=k)
        r = fj.simulate(p, ctrl, fj.HOTP(4.2146e-3, 2.928, math.radians(5), math.radians(45)),
                        t_span=(0.0, 6.0), dt=1e-3)
        assert r.metadata["integrator"] == "dop853-compiled"
        tm = tracking_metrics(r, 2.928, tol=1e-3)
        for key in ("peak_motor_torque_Nm", "residual_vibration_amplitude_rad", "iae"):
            assert table[key][j] == pytest.approx(tm[key], rel=1e-12), (j, key)
