"""Executors for chunked studies: this process, or a Dask cluster.

The runner (:func:`flexjoint.studies.runner.run_chunked`) takes any
:class:`concurrent.futures.Executor`; this module only builds the common ones for the CLI:

``"local"``
    ``None``: chunks run in this process, each chunk parallel over its runs on the compiled
    kernel's threads (all cores).
``"dask"``
    A :mod:`dask.distributed` client's ``get_executor()``: with ``workers=N`` a
    ``LocalCluster`` of ``N`` worker processes (one thread each) on this machine, with
    ``scheduler="tcp://host:8786"`` an existing cluster. Workers compute chunks and return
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

from flexjoint.errors import FlexjointError, InvalidParameterError, check_int

__all__ = ["EXECUTORS", "ExecutorInfo", "open_executor"]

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


@contextlib.contextmanager
def open_executor(kind: str = "local", *, workers: int | None = None,
                  scheduler: str | None = None) -> Iterator[ExecutorInfo]:
    """Open the executor of a study (context manager; closes the cluster it started).

    Parameters
    ----------
    kind : {"local", "dask"}
    workers : int, optional
        Dask only: worker processes of a new ``LocalCluster`` (default: the machine's
        cores).
    scheduler : str, optional
        Dask only: address of an existing scheduler (then ``workers`` is not allowed).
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
    if workers is not None:
        workers = check_int("--workers", workers, minimum=1)
    dd = _import_dask()
    if scheduler is not None:
        try:
            client = dd.Client(scheduler)  # timeout: distributed.comm.timeouts.connect
        except (OSError, TimeoutError) as exc:
            raise InvalidParameterError(
                f"--scheduler {scheduler!r}: cannot connect ({exc}); check the address "
                "(tcp://host:8786) and that the scheduler runs") from None
        try:
            n = len(client.scheduler_info().get("workers", {}))
            yield ExecutorInfo("dask", n, scheduler, client.get_executor(), client)
        finally:
            client.close()
        return
    n = workers or os.cpu_count() or 1
    cluster = dd.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                              dashboard_address=":0", silence_logs=40)
    try:
        client = dd.Client(cluster)
        try:
            yield ExecutorInfo("dask", n, cluster.scheduler_address, client.get_executor(),
                               client)
        finally:
            client.close()
    finally:
        cluster.close()
