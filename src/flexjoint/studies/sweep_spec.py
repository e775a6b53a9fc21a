"""What a sweep command is: its option schema entries and :class:`SweepCommand` (issue 22).

The two sweepable commands (``track`` in :mod:`flexjoint.studies.sweep`, ``arm-track`` in
:mod:`flexjoint.studies.arm_sweep`) both build on this module, so neither imports the other at
run time except ``sweep`` -> ``arm_sweep`` (the registry loads ``arm-track`` on first use).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from flexjoint.errors import InvalidParameterError

__all__ = ["SweepCommand", "require_duration_after"]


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
    (a batch); ``run_group`` returns ``{metric: array}`` for :attr:`metrics` (``diverged``
    last); ``check(design)`` rejects designs that would make some run invalid.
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
