"""``run_reproduction``: call every figure builder, then the claims table."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from flexjoint.errors import InvalidTypeError
from flexjoint.experiments.reproduction import fe1, fixed_time_property, plans, pso, tracking
from flexjoint.experiments.reproduction._context import BuildContext
from flexjoint.experiments.reproduction.claims import build_claims
from flexjoint.experiments.reproduction.config import (
    FIGURE_KEYS,
    ReproductionConfig,
    backend_for,
)
from flexjoint.experiments.reproduction.data import FigureData, ReproductionData
from flexjoint.models.params import JointParams

__all__ = ["FIGURE_BUILDERS", "STAGES", "run_reproduction"]

#: one builder per figure (key -> callable(BuildContext) -> FigureData)
FIGURE_BUILDERS: dict[str, Callable[[BuildContext], FigureData]] = {
    "fig03_fe1": fe1.build_fig03_fe1,
    "fig04_fe1_derivative": fe1.build_fig04_fe1_derivative,
    "fig05_hotp_case1": plans.build_fig05_hotp_case1,
    "fig06_hotp_case2": plans.build_fig06_hotp_case2,
    "fig07_hotp_vs_cubic": plans.build_fig07_hotp_vs_cubic,
    "fig08_pso_residual": pso.build_fig08_pso_residual,
    "fig09_track_eta5_ts1": tracking.build_fig09_track_eta5_ts1,
    "fig10_track_eta5_ts2": tracking.build_fig10_track_eta5_ts2,
    "fig11_track_eta15_ts1": tracking.build_fig11_track_eta15_ts1,
    "fig12_track_eta15_ts2": tracking.build_fig12_track_eta15_ts2,
    "fixed_time_property": fixed_time_property.build_fixed_time_property,
}
assert list(FIGURE_BUILDERS) == list(FIGURE_KEYS)

#: (timing name, progress text, progress fraction at its start (from measured stage times),
#: figures, summary builders) in run order
STAGES: tuple = (
    ("figs_3_4", "Figs. 3-4: nonlinear function f_e1", 0.0,
     ("fig03_fe1", "fig04_fe1_derivative"), (fe1.summarise_fe1,)),
    ("figs_5_8", "Figs. 5-8: HOTP cases, Table 2, PSO", 0.01,
     ("fig05_hotp_case1", "fig06_hotp_case2", "fig07_hotp_vs_cubic", "fig08_pso_residual"),
     (plans.summarise_plans, pso.summarise_pso)),
    ("figs_9_12", "Figs. 9-12: fixed-time vs finite-time NTSMC", 0.72,
     ("fig09_track_eta5_ts1", "fig10_track_eta5_ts2", "fig11_track_eta15_ts1",
      "fig12_track_eta15_ts2"),
     (tracking.summarise_tracking, tracking.summarise_integrator_check,
      tracking.summarise_initial_condition_readings)),
    ("fixed_time_sweep", "Fixed-time property: e1(0) sweep", 0.86,
     ("fixed_time_property",), (fixed_time_property.summarise_sweep,)),
)


class _Monotone:
    """``progress`` that never goes back and stays below the current stage's end."""

    def __init__(self, progress):
        self.progress = progress
        self.last = 0.0
        self.end = 1.0

    def __call__(self, stage: str, fraction: float) -> None:
        self.last = min(max(float(fraction), self.last), max(self.end, self.last))
        self.progress(stage, self.last)


def run_reproduction(config: ReproductionConfig | None = None, *,
                     params: JointParams | None = None,
                     progress: Callable[[str, float], None] | None = None,
                     compiled: bool = True) -> ReproductionData:
    """Compute every figure's data, the summary numbers and the claims table (no I/O).

    Parameters
    ----------
    config : ReproductionConfig, optional
        Run settings (default: full run, seed 2024, no link length).
    params : JointParams, optional
        Plant parameters (default: :meth:`JointParams.paper`, section 4.1).
    progress : callable(stage: str, fraction: float), optional
        Called as each stage starts (fraction of the work done, 0..1). Numerics never
        print: the CLI turns this into a progress bar on a terminal.
    compiled : bool
        Run the tracking simulations on the compiled kernels (``"rk4-zoh-compiled"``,
        ``"rk4-compiled"``; default) instead of the numpy backends ``config.method`` names.
        Same integrator, same numbers to rounding (the summary agrees to ~1e-12), ~50x
        faster; ``False`` runs the readable numpy reference.

    Returns
    -------
    ReproductionData
    """
    cfg = ReproductionConfig() if config is None else config
    if not isinstance(cfg, ReproductionConfig):
        raise InvalidTypeError(f"config must be a ReproductionConfig, got {type(cfg).__name__}")
    p = JointParams.paper() if params is None else params
    if not isinstance(p, JointParams):
        raise InvalidTypeError(f"params must be a JointParams, got {type(p).__name__}")
    if progress is not None and not callable(progress):
        raise InvalidTypeError("progress must be a callable(stage, fraction) or None")
    if not isinstance(compiled, (bool, np.bool_)):
        raise InvalidTypeError(f"compiled must be True or False, got {compiled!r}")
    note = _Monotone(progress or (lambda stage, frac: None))
    ctx = BuildContext(cfg, p, backend_for(cfg.method, bool(compiled)), note)
    figs: dict[str, FigureData] = {}
    timings: dict[str, float] = {}
    ends = [s[2] for s in STAGES[1:]] + [0.98]
    for (name, text, frac, keys, summarisers), end in zip(STAGES, ends, strict=True):
        t0 = time.perf_counter()
        note.end = end     # a builder's own note stays inside its stage
        # the bar moves within a stage: one step per figure and per summary
        n_parts = len(keys) + len(summarisers)
        for i, key in enumerate(keys):
            ctx.note(text, frac + (end - frac) * i / n_parts)
            figs[key] = FIGURE_BUILDERS[key](ctx)
        for i, summarise in enumerate(summarisers, start=len(keys)):
            ctx.note(text, frac + (end - frac) * i / n_parts)
            summarise(ctx)
        timings[name] = time.perf_counter() - t0
    ctx.note("claims table", 0.98)
    ctx.summary["doubtful_settings"] = ctx.doubtful
    claims = build_claims(cfg, ctx.summary)
    timings["total"] = float(sum(timings.values()))
    figs = {k: figs[k] for k in FIGURE_KEYS}
    return ReproductionData(cfg, p, figs, ctx.summary, claims, ctx.sources, timings)
