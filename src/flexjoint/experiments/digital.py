"""The digital-controller study in its fast form, for the report (issue 27, item 3).

:func:`digital_summary` runs a few combinations of :func:`flexjoint.studies.digital.
run_digital_study` (the §4.2 single joint) and :func:`~flexjoint.studies.digital.
run_planar2_study` (the planar2 move) — seconds, not minutes — and returns them JSON-ready
with their one-line answers; the answers hold *for the tested combinations only*. The full
grid is ``flexjoint digital --out DIR`` (:data:`FULL_COMMAND`).
"""

from __future__ import annotations

import json
import math
import time
from typing import Any

__all__ = ["FAST_GRID", "FAST_PLANAR2_GRID", "FULL_COMMAND", "digital_summary",
           "study_from_dict"]

_NUMERIC = ("convergence_time_s", "residual_rad", "peak_torque_Nm", "max_error_rad",
            "iae_rad_s", "chattering_Nm")

#: the single joint's fast grid: 3 rates x 1 delay x 2 encoders x 2 sensings x friction
FAST_GRID = {"rate_hz": (1000.0, 2000.0, 5000.0), "delay": (1,), "bits": (12, 17),
             "sensing": ("full", "motor+observer"), "friction": ("off", "on")}
#: the planar2 move's fast grid: 2 kHz, no delay and one sample, 2 encoders, 2 sensings
FAST_PLANAR2_GRID = {"rate_hz": (2000.0,), "delay": (0, 1), "bits": (17, 20),
                     "sensing": ("full", "motor+observer"), "friction": ("off",)}
#: the command that runs the whole grid (both scenarios, 240 + 240 runs)
FULL_COMMAND = "flexjoint digital --out results/digital"


def _finite(obj):
    """nan/inf -> None (the reproduction's summary is finite JSON; a convergence time that
    never settles is nan in the study)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


def _jsonable(study) -> dict[str, Any]:
    from flexjoint._io import json_default

    return _finite(json.loads(json.dumps(study.to_dict(), default=json_default)))


def study_from_dict(d: dict[str, Any]):
    """The :class:`~flexjoint.studies.digital.DigitalStudy` of a :func:`digital_summary`
    entry (None -> nan), e.g. to draw it."""
    from flexjoint.studies.digital import DigitalStudy

    def nan(v):
        return math.nan if v is None else v

    def row(r):
        return {k: (nan(v) if k in _NUMERIC else v) for k, v in r.items()}

    return DigitalStudy(tuple(row(r) for r in d["rows"]), row(d["continuous"]),
                        {float(k): row(v) for k, v in d["ideal_digital"].items()},
                        d["settings"])


def digital_summary(*, quick: bool = False, grid: dict | None = None,
                    planar2_grid: dict | None = None, timed: bool = True) -> dict[str, Any]:
    """``{"single": study dict, "planar2": study dict, "grids": ..., "full_command": ...,
    "seconds": {...}}`` of the fast grids (``quick`` drops the planar2 move's delay axis;
    ``grid`` / ``planar2_grid`` override :data:`FAST_GRID` / :data:`FAST_PLANAR2_GRID`),
    finite JSON (nan -> None). ``timed=False`` leaves the wall-clock times out (the
    reproduction's summary.json is byte-identical for the same inputs; its times go to
    timings.json)."""
    from flexjoint.studies.digital import run_digital_study, run_planar2_study

    g1 = dict(FAST_GRID if grid is None else grid)
    p2 = dict(FAST_PLANAR2_GRID if planar2_grid is None else planar2_grid)
    if quick and planar2_grid is None:
        p2["delay"] = (0,)
    t0 = time.perf_counter()
    single = run_digital_study(grid=g1)
    t1 = time.perf_counter()
    planar2 = run_planar2_study(grid=p2)
    t2 = time.perf_counter()
    out = {"single": _jsonable(single), "planar2": _jsonable(planar2),
           "grids": {"single": {k: list(v) for k, v in g1.items()},
                     "planar2": {k: list(v) for k, v in p2.items()}},
           "full_command": FULL_COMMAND}
    if timed:
        out["seconds"] = {"single": t1 - t0, "planar2": t2 - t1}
    else:
        for key in ("single", "planar2"):
            out[key]["settings"].pop("wall_time_s", None)
    return out
