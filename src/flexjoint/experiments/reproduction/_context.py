"""What the figure builders share: settings, plant, collected results, cached runs."""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flexjoint.errors import InvalidParameterError
from flexjoint.experiments.reproduction.config import ReproductionConfig
from flexjoint.models.params import JointParams

__all__ = ["BuildContext", "amplitude", "curves_table", "optional_floats"]


@dataclass
class BuildContext:
    """State of one :func:`run_reproduction` call, handed to every builder.

    Builders add their summary numbers to ``summary`` and their provenance to ``sources``;
    expensive shared computations (section 4.1, the tracking runs) are computed once and
    kept in ``cache``.
    """

    config: ReproductionConfig
    params: JointParams
    backend: str
    note: Callable[[str, float], None]
    summary: dict[str, Any] = field(default_factory=dict)
    sources: dict[str, str] = field(default_factory=dict)
    doubtful: list[str] = field(default_factory=list)
    cache: dict[str, Any] = field(default_factory=dict)

    def cached(self, name: str, compute: Callable[[], Any]) -> Any:
        """``compute()`` once per run, stored under ``name``."""
        if name not in self.cache:
            self.cache[name] = compute()
        return self.cache[name]

    def fixed_time(self, T_s: float, fe1: str = "c1"):
        """The section-4.2 fixed-time NTSMC (doubtful-setting warnings recorded)."""
        return self.config.fixed_time(T_s, fe1, self.doubtful)


def amplitude(y) -> float:
    """Half peak-to-peak of a signal [same unit]."""
    y = np.asarray(y, dtype=float)
    return 0.5 * float(np.max(y) - np.min(y))


def label_slug(label: str) -> str:
    """A curve label as a CSV column suffix ('Table 2 t_f = 0.56 s' -> 'Table_2_t_f_0.56_s')."""
    return re.sub(r"[^0-9A-Za-z.]+", "_", label.replace("[10]", "")).strip("_")


def curves_table(curves) -> dict[str, np.ndarray]:
    """Section-4.1 TrajectoryCurves (same t grid length) -> one table in degrees."""
    n = max(c.t.size for c in curves)
    cols: dict[str, np.ndarray] = {}
    for c in curves:
        lab = label_slug(c.label)
        if c.t.size != n:
            raise InvalidParameterError("section-4.1 curves must share their sample count")
        cols[f"t_s_{lab}"] = c.t
        cols[f"angle_deg_{lab}"] = np.degrees(c.position)
        cols[f"velocity_deg_s_{lab}"] = np.degrees(c.velocity)
        cols[f"acceleration_deg_s2_{lab}"] = np.degrees(c.acceleration)
    return cols


def optional_floats(values) -> list[float | None]:
    """Array -> list of floats with ``None`` for non-finite entries (JSON-ready)."""
    return [None if not math.isfinite(x) else float(x) for x in np.asarray(values, float)]
