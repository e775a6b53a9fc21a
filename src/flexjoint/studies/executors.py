"""Executors for chunked studies: this process, or a Dask cluster.

The runner (:func:`flexjoint.studies.runner.run_chunked`) takes any
:class:`concurrent.futures.Executor`; this module only builds the common ones for the CLI:

``"local"``
    ``None``: chunks run in this process, each chunk parallel over its runs on the compiled
    kernel's threads (all cores).
``"dask"``
    A :mod:`dask.distributed` client's ``get_executor()``: with ``workers=N`` a
    ``LocalCluster`` of ``N`` worker processes (one thread each) on this machine -- its
    scheduler, workers and dashboard listen on 127.0.0.1 only unless ``host=`` asks
    otherwise; ``N`` is checked against the memory budget before anything starts -- with
    ``scheduler="tcp://host:8786"`` an existing cluster: the address is validated first
    (:func:`flexjoint._net.parse_scheduler_address`), then probed with a short TCP connect
    and joined within ``connect_timeout`` (default 5 s); a peer that does not answer like a
    Dask scheduler is named as such. Workers compute chunks and return
    arrays; this process (the client) owns the output folder. If a worker dies, the
    scheduler reruns its chunks elsewhere: the study completes with the same numbers.
    Needs the optional extra: ``pip install "flexjoint[dask]"``.

Nothing else in flexjoint imports dask.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from concurrent.futures import Executor
from dataclasses import dataclass, field
from typing import Any

from flexjoint.errors import FlexjointError, InvalidParameterError

__all__ = ["EXECUTORS", "ExecutorInfo", "open_executor", "check_workers", "planned_executor"]

EXECUTORS = ("local", "dask")


@dataclass
class ExecutorInfo:
    """What :func:`open_executor` made (for reports): kind, workers, address."""

    kind: str
    workers: int
    address: str | None = None
    executor: Executor | None = field(default=None, repr=False)
    client: Any = field(default=None, repr=False)

    @property
    def n_threads(self) -> int | None:
        """Kernel threads per chunk: all cores locally, one per task on Dask workers."""
        return None if self.kind == "local" else 1

    def to_dict(self) -> dict[str, Any]:
        return {"executor": self.kind, "workers": self.workers, "scheduler": self.address}


def _import_dask():
    try:
        import dask.distributed as dd
    except ImportError:
        raise FlexjointError(
            'the Dask executor needs dask.distributed: pip install "flexjoint[dask]"'
        ) from None
    return dd


def check_workers(workers, *, max_memory: int | None = None) -> int:
    """``--workers N``: an integer >= 1 whose processes fit the memory budget (each worker
    process is at least :data:`~flexjoint.studies.budget.PROCESS_BASE_BYTES`); refused
    with the estimate before a cluster starts."""
    from flexjoint.studies.budget import (
        PROCESS_BASE_BYTES,
        BudgetExceededError,
        format_bytes,
        machine_memory,
    )

    if isinstance(workers, bool) or not isinstance(workers, int):
        raise InvalidParameterError(f"--workers must be an integer >= 1, got {workers!r}")
    if workers < 1:
        raise InvalidParameterError(f"--workers must be >= 1, got {workers}")
    limit = max_memory if max_memory is not None else (machine_memory() // 2 or None)
    need = (workers + 1) * PROCESS_BASE_BYTES
    if limit is not None and need > limit:
        shown = f"{workers:,}" if workers < 10**15 else f"{float(workers):.3g}"
        raise BudgetExceededError(
            f"refusing to start: --workers {shown} means {shown} worker processes of "
            f"≈ {format_bytes(PROCESS_BASE_BYTES)} each (≈ {format_bytes(need)} with the "
            f"client), beyond --max-memory {format_bytes(limit)}; pass --workers <= "
            f"{max(1, limit // PROCESS_BASE_BYTES - 1)} (this machine has "
            f"{os.cpu_count() or 1} cores)")
    return workers


def planned_executor(kind: str = "local", *, workers: int | None = None,
                     scheduler: str | None = None, max_memory: int | None = None
                     ) -> ExecutorInfo:
    """What :func:`open_executor` would make, without starting or connecting anything: for
    a study's estimate before any process starts (a remote cluster counts as one worker
    until it is joined). ``workers`` of a local cluster is checked here
    (:func:`check_workers`)."""
    if kind != "dask":
        return ExecutorInfo("local", 1)
    if scheduler is not None:
        return ExecutorInfo("dask", 1, scheduler)
    n = os.cpu_count() or 1 if workers is None else check_workers(workers,
                                                                  max_memory=max_memory)
    return ExecutorInfo("dask", n)


def _bracket(host: str) -> str:
    return f"[{host}]" if ":" in host else host


def _connect(dd, url: str, given: str, timeout: float):
    """``dd.Client(url)`` within ``timeout`` s; every failure as one named input error.

    The peer is first spoken to with Dask's own comm handshake (no client object yet, so a
    failure leaves nothing behind to close): a peer that answers other bytes (a web server,
    garbage, a huge bogus frame size) is named as not a Dask scheduler.
    """
    import asyncio

    import dask
    from distributed.comm import connect

    async def handshake():
        comm = await connect(url, timeout=timeout)
        await comm.close()

    try:
        asyncio.run(asyncio.wait_for(handshake(), timeout))
    except (OSError, TimeoutError) as exc:
        reason = " ".join(str(exc).split())[:120] or type(exc).__name__
        raise InvalidParameterError(
            f"--scheduler {given!r}: no Dask scheduler answered within {timeout:g} s "
            f"({reason}); check the address and --connect-timeout") from None
    except Exception as exc:  # noqa: BLE001 - e.g. MemoryError of a huge bogus frame size
        raise InvalidParameterError(
            f"--scheduler {given!r}: the peer does not speak the Dask protocol (it answered "
            f"bytes that are not a Dask message: {type(exc).__name__}); check that the "
            "address is a Dask scheduler's (dask scheduler prints it)") from None
    with dask.config.set({"distributed.comm.timeouts.connect": f"{timeout}s"}):
        try:
            return dd.Client(url, timeout=f"{timeout}s", set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise InvalidParameterError(
                f"--scheduler {given!r}: cannot join the scheduler within {timeout:g} s "
                f"({type(exc).__name__}); check --connect-timeout") from None


@contextlib.contextmanager
def open_executor(kind: str = "local", *, workers: int | None = None,
                  scheduler: str | None = None, connect_timeout: float | None = None,
                  max_memory: int | None = None, host: str = "127.0.0.1"
                  ) -> Iterator[ExecutorInfo]:
    """Open the executor of a study (context manager; closes the cluster it started).

    Parameters
    ----------
    kind : {"local", "dask"}
    workers : int, optional
        Dask only: worker processes of a new ``LocalCluster`` (default: the machine's
        cores); refused beyond ``max_memory`` before the cluster starts.
    scheduler : str, optional
        Dask only: address of an existing scheduler (then ``workers`` is not allowed);
        validated before connecting.
    connect_timeout : float, optional
        Seconds to reach ``scheduler`` (default
        :data:`flexjoint._net.DEFAULT_CONNECT_TIMEOUT_S`, 5 s).
    max_memory : int, optional
        Memory budget [bytes] (default: half the machine's RAM).
    host : str
        Interface a new ``LocalCluster`` (scheduler, workers, dashboard) listens on
        (default 127.0.0.1: this machine only).
    """
    if kind not in EXECUTORS:
        raise InvalidParameterError(f"--executor must be one of {', '.join(EXECUTORS)}, got "
                                    f"{kind!r}")
    if kind == "local":
        if workers is not None or scheduler is not None:
            raise InvalidParameterError(
                "--workers and --scheduler apply to --executor dask; the local executor "
                "already uses every core (compiled kernel threads)")
        yield ExecutorInfo("local", 1)
        return
    if workers is not None and scheduler is not None:
        raise InvalidParameterError(
            "give either --workers N (start a local Dask cluster) or --scheduler ADDRESS "
            "(use a running one), not both")
    if scheduler is not None:
        from flexjoint._net import (
            DEFAULT_CONNECT_TIMEOUT_S,
            check_timeout,
            parse_scheduler_address,
            probe_tcp,
        )

        timeout = check_timeout(DEFAULT_CONNECT_TIMEOUT_S if connect_timeout is None
                                else connect_timeout)
        address = parse_scheduler_address(scheduler)   # before anything connects
        dd = _import_dask()
        probe_tcp(address, timeout)                    # refused/unreachable: at once, named
        client = _connect(dd, address.url, scheduler, timeout)
        try:
            n = len(client.scheduler_info().get("workers", {}))
            yield ExecutorInfo("dask", n, scheduler, client.get_executor(), client)
        finally:
            client.close()
        return
    n = check_workers(workers if workers is not None else (os.cpu_count() or 1),
                      max_memory=max_memory)
    dd = _import_dask()
    from flexjoint._net import listen_address

    where = listen_address(host, "host")
    cluster = dd.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                              host=where.sockaddr[0],
                              dashboard_address=f"{_bracket(where.sockaddr[0])}:0",
                              silence_logs=40)
    try:
        client = dd.Client(cluster)
        try:
            yield ExecutorInfo("dask", n, cluster.scheduler_address, client.get_executor(),
                               client)
        finally:
            client.close()
    finally:
        cluster.close()
