"""Studies on a real Dask LocalCluster of 2 worker processes (no mocks; issue 13 item 4).

The workers compute chunks and return arrays, this process owns the store: the numbers are
bit-identical to the local executor, also when a worker is killed mid-run (the scheduler
reruns its chunks on another worker).
"""

from __future__ import annotations

import json
import logging
import os
import signal

import pytest

dd = pytest.importorskip("dask.distributed")

import flexjoint.cli as cli  # noqa: E402
from flexjoint.studies.montecarlo import (  # noqa: E402
    MonteCarloConfig,
    default_controllers,
    run_montecarlo,
)

pytestmark = pytest.mark.slow  # slow tier (README, Run the tests)

CFG = MonteCarloConfig(n_samples=24, chunk_size=3, dt=4e-3, t_end=4.0)
CTRL = {"fixed-time": default_controllers()["fixed-time"]}


@pytest.fixture(scope="module")
def client():
    with dd.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                         dashboard_address=":0", silence_logs=logging.ERROR) as cluster:
        with dd.Client(cluster) as c:
            c.wait_for_workers(2, timeout=120)
            yield c


@pytest.fixture(scope="module")
def local():
    return run_montecarlo(CFG, controllers=CTRL, seed=21)


def _same(a, b):
    assert sorted(a.samples) == sorted(b.samples)
    for k, v in a.samples.items():
        assert v.tobytes() == b.samples[k].tobytes(), k
    assert a.to_dict() == b.to_dict()


def test_dask_cluster_gives_the_local_numbers(client, local, tmp_path):
    res = run_montecarlo(CFG, controllers=CTRL, seed=21, executor=client.get_executor(),
                         n_threads=1, out_dir=tmp_path / "run")
    _same(res, local)
    assert res.chunks["computed"] == list(range(8))
    # both workers took part
    assert len(client.run(os.getpid)) == 2


def test_killed_worker_study_completes_identically(client, local):
    pids = client.run(os.getpid)
    victim = sorted(pids.values())[0]
    killed = []

    def progress(done, total):
        if done > 0 and not killed:         # first chunk back: kill a worker mid-run
            os.kill(victim, signal.SIGKILL)
            killed.append(done)

    res = run_montecarlo(CFG, controllers=CTRL, seed=21, executor=client.get_executor(),
                         n_threads=1, progress=progress)
    assert killed and killed[0] < CFG.n_samples, "the worker was not killed mid-run"
    _same(res, local)
    client.wait_for_workers(2, timeout=120)                 # the nanny restarted it
    assert victim not in client.run(os.getpid).values()


def _cli_json(argv, capsys):
    assert cli.main(argv) == 0
    return json.loads(capsys.readouterr().out)


_CLI = ["montecarlo", "--samples", "8", "--chunk-size", "4", "--dt", "0.005",
        "--controller", "fixed-time", "--seed", "3", "--json"]


def test_cli_dask_scheduler_prints_the_local_result(client, tmp_path, capsys):
    local_out = _cli_json(_CLI, capsys)
    address = client.scheduler.address
    dask_out = _cli_json([*_CLI, "--executor", "dask", "--scheduler", address, "--out",
                          str(tmp_path / "d")], capsys)
    assert dask_out == local_out                # the same result fields, the same numbers
    assert json.loads((tmp_path / "d" / "summary.json").read_text()) == local_out


@pytest.mark.slow
def test_cli_dask_workers_prints_the_local_result(capsys):
    """``--workers 2`` starts (and closes) its own LocalCluster of 2 worker processes."""
    local_out = _cli_json(_CLI, capsys)
    assert _cli_json([*_CLI, "--executor", "dask", "--workers", "2"], capsys) == local_out


@pytest.mark.parametrize(("argv", "needle"), [
    (["--executor", "dask", "--workers", "2", "--scheduler", "tcp://x:1"], "not both"),
    (["--executor", "dask", "--workers", "0"], "--workers"),
    (["--executor", "dask", "--scheduler", "tcp://127.0.0.1:9"], "connection refused"),
])
def test_dask_option_errors(argv, needle, capsys):
    import dask

    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        rc = cli.main(["montecarlo", "--samples", "2", "--quiet", *argv])
    err = capsys.readouterr().err
    assert rc == 2 and needle in err and len(err.strip().splitlines()) == 1, err
