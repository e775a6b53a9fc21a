"""Figs. 5-7: the HOTP cases of section 4.1 (angle, velocity, acceleration)."""

from __future__ import annotations

import numpy as np

from flexjoint.experiments.reproduction._context import BuildContext, curves_table
from flexjoint.experiments.reproduction.data import FigureData
from flexjoint.experiments.section41 import run_section41
from flexjoint.trajectories import HOTP, hotp_monotonic_interval

__all__ = ["section41", "build_fig05_hotp_case1", "build_fig06_hotp_case2",
           "build_fig07_hotp_vs_cubic", "summarise_plans", "SOURCE_41"]

SOURCE_41 = "flexjoint.experiments.section41.run_section41"


def section41(ctx: BuildContext):
    """:func:`run_section41` with the run's settings (computed once per run)."""
    cfg = ctx.config
    return ctx.cached("section41", lambda: run_section41(
        ctx.params, rng=cfg.seed, n_particles=cfg.pso_particles,
        iterations=cfg.pso_iterations, n_points=201 if cfg.quick else 401,
        series_duration=8.0, series_points=401 if cfg.quick else 1601))


def _plans(ctx: BuildContext, key: str, curves, title: str, ref: str) -> FigureData:
    ctx.sources[key] = SOURCE_41
    return FigureData(key, title, ref, {"": curves_table(curves)},
                      {"labels": [c.label for c in curves]})


def build_fig05_hotp_case1(ctx: BuildContext) -> FigureData:
    """Fig. 5: HOTP (ε6 = 1) for t_f = 3-5 s."""
    return _plans(ctx, "fig05_hotp_case1", section41(ctx).case1,
                  "Case 1: HOTP (ε6 = 1) for t_f = 3-5 s, η0 = 10°, ηf = 45°", "Figure 5")


def build_fig06_hotp_case2(ctx: BuildContext) -> FigureData:
    """Fig. 6: HOTP (ε6 = 1) for η0 = 0-10°."""
    return _plans(ctx, "fig06_hotp_case2", section41(ctx).case2,
                  "Case 2: HOTP (ε6 = 1) for η0 = 0-10°, ηf = 45°, t_f = 3 s", "Figure 6")


def build_fig07_hotp_vs_cubic(ctx: BuildContext) -> FigureData:
    """Fig. 7: HOTP (ε6 = 1) vs the cubic spline (the cubic's acceleration jumps at 0, t_f)."""
    return _plans(ctx, "fig07_hotp_vs_cubic", section41(ctx).case3,
                  "Case 3: HOTP (ε6 = 1) vs cubic spline, η0 = 0°, ηf = 10°, t_f = 3 s",
                  "Figure 7")


def summarise_plans(ctx: BuildContext) -> None:
    """``case3`` (acceleration steps at the ends) and the monotone ε6 interval (claim S2)."""
    hotp3, cubic3 = section41(ctx).case3
    ctx.summary["case3"] = {
        "hotp_acceleration_at_start_rad_s2": float(abs(hotp3.acceleration[0])),
        "hotp_acceleration_at_end_rad_s2": float(abs(hotp3.acceleration[-1])),
        "cubic_acceleration_at_start_rad_s2": float(abs(cubic3.acceleration[0])),
        "cubic_acceleration_at_end_rad_s2": float(abs(cubic3.acceleration[-1])),
    }
    lo, hi = hotp_monotonic_interval()
    ctx.summary["monotone_eps6_interval"] = {"min": lo, "max": hi}
    # independent check of the interval: sample p'(τ) of the HOTP on a grid
    tau = np.linspace(0.0, 1.0, 401)
    ctx.summary["monotone_eps6_sampled"] = {
        str(e6): bool(np.all(HOTP(e6, 1.0).evaluate(tau, order=1)[1] >= -1e-12))
        for e6 in (-10.5, -10.0, 0.0, 1.0, 10.0, 10.5)}
