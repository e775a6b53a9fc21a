"""What a sweep command is: its option schema entries and :class:`SweepCommand` (issue 22).

The two sweepable commands (``track`` in :mod:`flexjoint.studies.sweep`, ``arm-track`` in
:mod:`flexjoint.studies.arm_sweep`) both build on this module, so neither imports the other at
run time except ``sweep`` -> ``arm_sweep`` (the registry loads ``arm-track`` on first use).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from flexjoint.errors import InvalidParameterError

__all__ = ["SweepCommand", "require_duration_after", "ROW_STATUS", "TEXT_WIDTH", "empty_column",
           "row_status", "reduced_rows"]

#: the status columns of every sweep row, after its metrics: ``diverged`` (the run ran away:
#: status DIVERGED), ``status`` (:class:`flexjoint.simulation.Status` code, 0 = success),
#: ``fallback`` (the driver's integrator fallback of ``solver="auto"`` for this run, empty when
#: none) and ``message`` (the driver's message of a failed run: joint, time and bound of a
#: runaway; empty for a success)
ROW_STATUS = ("diverged", "status", "fallback", "message")
#: characters kept of a row's text columns (fixed width: every chunk has the same dtype)
TEXT_WIDTH = 200
_TEXT = f"<U{TEXT_WIDTH}"


def empty_column(name: str, n: int) -> np.ndarray:
    """The column ``name`` of ``n`` rows before they are computed (nan metrics, no status)."""
    if name == "diverged":
        return np.zeros(n, dtype=bool)
    if name == "status":
        return np.zeros(n, dtype=np.int64)
    if name in ("fallback", "message"):
        return np.full(n, "", dtype=_TEXT)
    return np.full(n, np.nan)


def _text(values: Sequence[str | None]) -> np.ndarray:
    out = [("" if v is None else str(v)) for v in values]
    return np.array([v if len(v) <= TEXT_WIDTH else v[:TEXT_WIDTH - 1] + "…" for v in out],
                    dtype=_TEXT)


def row_status(status, fallback: Sequence[str | None], message: Sequence[str | None]
               ) -> dict[str, np.ndarray]:
    """The :data:`ROW_STATUS` columns of rows with ``status`` codes, fallbacks and messages."""
    from flexjoint.simulation.result import Status

    status = np.asarray(status, dtype=np.int64).reshape(-1)
    return {"diverged": status == int(Status.DIVERGED), "status": status,
            "fallback": _text(fallback), "message": _text(message)}


def reduced_rows(result, n: int, metrics: Sequence[str],
                 alone: Callable[[int], Any] | None = None) -> dict[str, np.ndarray]:
    """The rows of a reduced ``simulate(..., reduce=...)`` result of ``n`` runs (a batch, or
    one run): its ``result.metrics`` (nan for a failed run), status, fallback and the message
    of a failed run (``result.messages``: each run's own). A kernel's reduction names the
    time of a runaway but not the joint and quantity: ``alone(i)`` (run ``i`` simulated alone
    with its histories, the same numbers; called for failed runs only) gives each failed row
    the driver's full message."""
    out = {k: np.asarray(result.metrics[k], dtype=float).reshape(n) for k in metrics}
    status = np.asarray(result.status, dtype=np.int64).reshape(n)
    fell = np.broadcast_to(np.asarray(result.fallback_runs, dtype=bool), status.shape)
    messages = [""] * n
    own = np.asarray(result.messages, dtype=object).reshape(n)    # each run's own message
    for i in np.flatnonzero(status != 0):
        messages[i] = str(own[i]) if alone is None else alone(int(i)).message
    out.update(row_status(status, [result.fallback if f else "" for f in fell], messages))
    return out


def runs_one_by_one(runs: Sequence[tuple], metrics: Sequence[str], columns: Sequence[str],
                    alone: bool = False) -> dict[str, np.ndarray]:
    """The rows (``{column: array}`` of ``columns``) of ``runs`` simulated one reduced
    ``simulate(plant, controller, reference, **keywords)`` call each (``runs``: such
    4-tuples, the keywords with ``reduce=``), as :func:`reduced_rows`; ``alone``: a failed
    run's message from the run again with its histories (``reduce=None``)."""
    from flexjoint.simulation import simulate

    parts = []
    for plant, ctrl, ref, kw in runs:
        again = ((lambda _i, p=plant, c=ctrl, r=ref, k=kw: simulate(p, c, r,
                                                                     **{**k, "reduce": None}))
                 if alone else None)
        parts.append(reduced_rows(simulate(plant, ctrl, ref, **kw), 1, metrics, alone=again))
    return {k: np.concatenate([p[k] for p in parts]) for k in columns}


@dataclass(frozen=True)
class _Opt:
    default: Any
    kind: str                      # "pos", "real", "unit" (0, 1), "nonneg", "choice", "bool"
    choices: tuple[str, ...] = ()
    unit: str = ""


@dataclass(frozen=True)
class SweepCommand:
    """What a sweep runs: the command's options, result columns and how to run a group.

    ``group_key(row)`` says which runs of a chunk may share one call of ``run_group(rows)``
    (a batch); ``run_group`` returns ``{column: array}`` for :attr:`metrics` (the numeric
    metrics, then the :data:`ROW_STATUS` columns); ``check(design)`` rejects designs that
    would make some run invalid.
    """

    name: str
    options: Mapping[str, _Opt]
    aliases: Mapping[str, str]
    metrics: tuple[str, ...]
    group_key: Any
    run_group: Any
    check: Any
    best_metric: str
    figure_metrics: tuple[str, ...]

    @property
    def numeric(self) -> tuple[str, ...]:
        """The metric columns (floats; nan for a failed run), without :data:`ROW_STATUS`."""
        return tuple(k for k in self.metrics if k not in ROW_STATUS)


def require_sample_time_within(design) -> None:
    """Every run's controller samples within its run
    (``controller.sample_time <= simulation.duration``)."""
    _, ts_hi = design.value_range("controller.sample_time")
    d_lo, _ = design.value_range("simulation.duration")
    if not ts_hi <= d_lo:
        raise InvalidParameterError(
            f"controller.sample_time must be <= simulation.duration, got sample times up to "
            f"{ts_hi!r} s and duration from {d_lo!r} s")


def require_duration_after(design, tf_key: str) -> None:
    """Every run of ``design`` (a :class:`~flexjoint.studies.sweep.SweepDesign`) simulates
    past its plan (``simulation.duration > tf_key``)."""
    d_lo, _ = design.value_range("simulation.duration")
    _, tf_hi = design.value_range(tf_key)
    if not d_lo > tf_hi:
        raise InvalidParameterError(
            f"every run needs simulation.duration > {tf_key} (the residual vibration is "
            f"measured after t_f), but the sweep reaches duration={d_lo!r} s with "
            f"tf={tf_hi!r} s; e.g. --set simulation.duration={tf_hi + 1.5:g}")
