"""Studies on the compiled batch path, executors and budgets (issue 13; sweeps: test_sweep.py)."""

from __future__ import annotations

import concurrent.futures as cf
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
    simulate_perturbed,
)
from flexjoint.studies.runner import run_chunked

P = fj.JointParams.paper()
SMALL = MonteCarloConfig(n_samples=12, chunk_size=4, dt=2e-3, t_end=4.0)


# ------------------------------------------------------------------ the chunk: one simulate call
@pytest.mark.parametrize("x0", ["on_reference", "rest_at_zero"])
@pytest.mark.parametrize("name", ["fixed-time", "finite-time"])
def test_chunk_equals_per_sample_simulate_with_histories(name, x0):
    """A chunk (one batched, kernel-reduced simulate call) gives the metrics of each sample
    simulated alone with full histories and reduced by simulation.reduce (independent
    path: one run, the full-buffer kernel with direct sines, numpy reduction). The kernel
    evaluates the 16-component noise as a comb (to ~1e-13 N·m of the direct sum) and the
    sampled law in lockstep lanes with polynomial exp/log (<= 4 ulp): rtol 1e-9 for the
    fixed-time law; 1e-7 for the finite-time law, whose chattering sign-like terms amplify
    rounding (3.8e-9 relative measured on the residual)."""
    from flexjoint.simulation.reduce import METRICS, Reduce, reduce_result
    from flexjoint.studies.montecarlo import perturbed_plants, sample_disturbance

    cfg = MonteCarloConfig(n_samples=4, dt=2e-3, t_end=4.0, x0=x0)
    inputs = sample_inputs(cfg, P, np.random.default_rng(3), 4)
    ctrl = default_controllers()[name]
    a = simulate_perturbed(ctrl, P, default_reference(), cfg, inputs)
    assert set(a) == {*METRICS, "diverged", "fallback"}
    for i, plant in enumerate(perturbed_plants(P, inputs)):
        one = fj.simulate(plant, ctrl, default_reference(), (0.0, cfg.t_end), model=P,
                          disturbance=sample_disturbance(cfg, inputs, i), dt=cfg.dt,
                          initial_condition=x0)
        want = reduce_result(one, Reduce(tol=cfg.tol))
        for k in METRICS:
            np.testing.assert_allclose(a[k][i], want[k], atol=1e-15, err_msg=k,
                                       rtol=1e-9 if name == "fixed-time" else 1e-7)
        assert not a["diverged"][i] and not a["fallback"][i]


def test_chunk_flags_divergence_without_stale_rows():
    cfg = MonteCarloConfig(n_samples=3, dt=1e-3, t_end=4.0)
    inputs = sample_inputs(cfg, P, np.random.default_rng(0), 3)
    inputs["step_amplitude_Nm"] = np.array([0.5, 1e4, 0.5])   # 10 kN·m: the link runs away
    inputs["step_time_s"] = np.array([1.0, 1.0, 1.0])
    a = simulate_perturbed(default_controllers()["fixed-time"], P, default_reference(), cfg,
                           inputs)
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
    (["--samples", "3", "--dt", "1e-7", "--plan", "flatness"], r"exceeds --max-memory"),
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


# the sweeps (track and arm-track): tests/test_sweep.py, tests/test_arm_sweep.py
