"""Fig. 8: PSO convergence and the residual link vibration (Table 2, HOTP vs cubic)."""

from __future__ import annotations

import numpy as np

from flexjoint.analysis.vibration import cubic_residual, hotp_residual
from flexjoint.experiments.reproduction._context import BuildContext, label_slug
from flexjoint.experiments.reproduction.config import PAPER_OPT_EPS6, PAPER_OPT_TF_S
from flexjoint.experiments.reproduction.data import FigureData
from flexjoint.experiments.reproduction.plans import SOURCE_41, section41
from flexjoint.experiments.section41 import residual_time_series
from flexjoint.optimize import optimize_hotp

__all__ = ["build_fig08_pso_residual", "summarise_pso", "iterations_to_converge",
           "STOP_EPS6", "STOP_TF_S"]

#: stopping rule of claim S4 (the paper gives none): the global best stays within these
#: distances of its final value
STOP_EPS6, STOP_TF_S = 0.01, 0.01


def iterations_to_converge(best_position_history) -> int:
    """Iterations until the global best (ε6, t_f) stays within (STOP_EPS6, STOP_TF_S) of
    its final value (0 = the initial swarm's best already does)."""
    ph = np.asarray(best_position_history, dtype=float)
    far = np.nonzero((np.abs(ph[:, 0] - ph[-1, 0]) > STOP_EPS6)
                     | (np.abs(ph[:, 1] - ph[-1, 1]) > STOP_TF_S))[0]
    return int(far[-1] + 1) if far.size else 0


def _residual_series(ctx: BuildContext):
    """Fig. 8 (b, c) series: section 4.1's plus the cubic at the paper's 2.928 s."""
    def compute():
        s41 = section41(ctx)
        opt = s41.optimum
        # Fig. 8(c) compares the HOTP and the cubic at the same duration (the paper's 2.928 s)
        series_c = residual_time_series(ctx.params, optimum=(opt.eps6, opt.t_f), duration=8.0,
                                        n_points=401 if ctx.config.quick else 1601,
                                        cubic_t_f=PAPER_OPT_TF_S)
        return list(s41.residual_series) + [sr for sr in series_c if sr.kind == "cubic"]
    return ctx.cached("residual_series", compute)


def build_fig08_pso_residual(ctx: BuildContext) -> FigureData:
    """Fig. 8: (a) PSO history, (b) Table 2 residuals, (c) HOTP vs cubic residual."""
    s41 = section41(ctx)
    opt = s41.optimum
    ph = opt.pso.best_position_history
    t_after = s41.residual_series[0].t_after
    tab_b = {"t_after_tf_s": t_after}
    tab_c = {"t_after_tf_s": t_after}
    for sr in _residual_series(ctx):
        col = "deviation_deg_" + label_slug(sr.label)
        if (sr.kind == "cubic" and abs(sr.t_f - PAPER_OPT_TF_S) < 1e-12) or \
                sr.label.startswith("HOTP"):
            tab_c[col] = np.degrees(sr.deviation)
        if sr.label.startswith("Table 2") or sr.label.startswith("HOTP optimum"):
            tab_b[col] = np.degrees(sr.deviation)
    ctx.sources["fig08_pso_residual"] = SOURCE_41 + " (optimize_hotp, residual_response)"
    return FigureData(
        "fig08_pso_residual",
        f"PSO and residual link vibration η − ηf after t_f (move 0° → 10°, seed "
        f"{ctx.config.seed})",
        "Figure 8",
        {"pso": {"iteration": np.arange(opt.history.size, dtype=float),
                 "best_normalised_amplitude": opt.history, "best_eps6": ph[:, 0],
                 "best_t_f_s": ph[:, 1]},
         "table2": tab_b, "hotp_vs_cubic": tab_c},
        {"eps6_opt": opt.eps6, "t_f_opt_s": opt.t_f})


def _seed_distribution(ctx: BuildContext) -> dict:
    """Claim S4: iterations-to-converge of the same PSO over ``pso_seeds`` seeds."""
    cfg = ctx.config
    seeds = [cfg.seed + k for k in range(cfg.pso_seeds)]
    its = []
    for sd in seeds:
        res = optimize_hotp(ctx.params, n_particles=cfg.pso_particles,
                            iterations=cfg.pso_iterations, rng=sd)
        its.append(iterations_to_converge(res.pso.best_position_history))
    arr = np.asarray(its)
    return {"seeds": seeds, "iterations_to_converge": its,
            "min": int(arr.min()), "median": float(np.median(arr)), "max": int(arr.max()),
            "n_at_most_3": int(np.sum(arr <= 3)),
            "stopping_rule": f"global best within {STOP_EPS6:g} (ε6) and {STOP_TF_S:g} s "
                             "(t_f) of its final value"}


def summarise_pso(ctx: BuildContext) -> None:
    """``pso``, ``table2`` and ``hotp_vs_cubic`` (claims A1, S3-S6)."""
    s41 = section41(ctx)
    cfg, w = ctx.config, ctx.params.omega
    opt = s41.optimum
    move = s41.table2[0].case3_rad / s41.table2[0].closed_form
    a_paper = s41.paper_optimum_residual
    a_cubic = float(cubic_residual(PAPER_OPT_TF_S, w))
    tf_scan = np.linspace(2.5, 3.5, 20001)
    tf_local = float(tf_scan[np.argmin(hotp_residual(PAPER_OPT_EPS6, tf_scan, w))])
    ctx.summary["pso"] = {
        "seed": cfg.seed, "n_particles": cfg.pso_particles, "n_iterations": cfg.pso_iterations,
        "eps6_opt": opt.eps6, "t_f_opt_s": opt.t_f,
        "normalised_amplitude_opt": opt.residual_normalized,
        "amplitude_opt_rad": opt.residual_normalized * move,
        "iterations_to_converge": iterations_to_converge(opt.pso.best_position_history),
        "iterations_to_converge_over_seeds": _seed_distribution(ctx),
        "iterations_to_1e-3": s41.iterations_to(1e-3),
        "global_minima_t_f_s_at_eps6_0": s41.quintic_zero_times.tolist(),
        "normalised_amplitude_at_paper_optimum": a_paper,
        "amplitude_at_paper_optimum_rad": a_paper * move,
        "normalised_amplitude_at_eq58_eps6": s41.eq58_residual,
        "t_f_local_optimum_at_paper_eps6_s": tf_local,
        "normalised_amplitude_at_local_optimum": float(hotp_residual(PAPER_OPT_EPS6,
                                                                     tf_local, w)),
        "move_rad": move,
    }
    ctx.summary["table2"] = [r.to_dict() for r in s41.table2]
    series = {sr.label: sr for sr in _residual_series(ctx)}
    ctx.summary["hotp_vs_cubic"] = {
        "t_f_s": PAPER_OPT_TF_S, "move_rad": move,
        "hotp_amplitude_rad": a_paper * move, "cubic_amplitude_rad": a_cubic * move,
        "ratio_cubic_over_hotp": a_cubic / a_paper,
        "series_amplitudes_rad": {k: v.amplitude_rad for k, v in series.items()},
    }
