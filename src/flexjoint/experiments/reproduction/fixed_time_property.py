"""The fixed-time property: time to converge versus the initial error, both controllers.

The bound is the controller's own :meth:`flexjoint.FixedTimeNTSMC.time_bounds` (Lemma 6
applied phase by phase; errata T6).
"""

from __future__ import annotations

import math

import numpy as np

from flexjoint.analysis import metrics
from flexjoint.experiments._simulate import simulate_model as simulate
from flexjoint.experiments.reproduction._context import BuildContext, optional_floats
from flexjoint.experiments.reproduction.config import PAPER_EQ58_EPS6, PAPER_OPT_TF_S
from flexjoint.experiments.reproduction.data import FigureData
from flexjoint.trajectories import HOTP

__all__ = ["T_S_SWEEP", "sweep_runs", "build_fixed_time_property", "summarise_sweep"]

#: T_s of the sweep [s]
T_S_SWEEP = 1.0
_BOUND_SOURCE = "flexjoint.FixedTimeNTSMC.time_bounds"


def sweep_runs(ctx: BuildContext) -> dict:
    """Both controllers from rest at ϑ̃(0) − e1(0) for e1(0) = 1° .. sweep_max_deg."""
    def compute():
        cfg = ctx.config
        e1_0_deg = np.linspace(1.0, cfg.sweep_max_deg, cfg.n_sweep)
        ref = HOTP(PAPER_EQ58_EPS6, PAPER_OPT_TF_S, math.radians(5.0),
                   math.radians(cfg.eta_f_deg))
        th0 = ref.start - np.radians(e1_0_deg)
        x0 = np.stack([th0, np.zeros_like(th0), th0, np.zeros_like(th0)], axis=1)
        span = (0.0, cfg.t_end_s)
        ctrl = ctx.fixed_time(T_S_SWEEP, "c1")
        fx = simulate(ctx.params, ctrl, ref, t_span=span, dt=cfg.dt_s, x0=x0,
                      solver=ctx.backend)
        ctx.note("Fixed-time property: finite-time sweep", 0.8)
        fn = simulate(ctx.params, cfg.finite_time(), ref, t_span=span, dt=cfg.dt_s, x0=x0,
                      solver=ctx.backend)
        tol = cfg.tol_e1_rad
        return {
            "e1_0_deg": e1_0_deg,
            "conv_fixed": np.asarray(metrics.convergence_time(fx.t, fx.e1, tol), float),
            "conv_finite": np.asarray(metrics.convergence_time(fn.t, fn.e1, tol), float),
            "region_fixed": np.asarray(metrics.first_time_below(fx.t, fx.e1, cfg.xi), float),
            "bounds": {k: float(v) for k, v in ctrl.time_bounds(tol).items()},
        }
    return ctx.cached("sweep", compute)


def build_fixed_time_property(ctx: BuildContext) -> FigureData:
    """Convergence time vs e1(0) for both controllers with the derived bounds."""
    cfg = ctx.config
    sw = sweep_runs(ctx)
    bounds = sw["bounds"]
    bound = bounds["convergence_bound_s"]
    e1_0_deg = sw["e1_0_deg"]
    ctx.sources["fixed_time_property"] = (
        f"flexjoint.simulate ({ctx.backend}), reference eq. 58 from 5° to 45°, plant "
        "at rest with "
        f"η = ϑ = ϑ̃(0) − e1(0); bound: {_BOUND_SOURCE}")
    return FigureData(
        "fixed_time_property",
        f"time to |e1| < {cfg.tol_e1_rad:g} rad vs initial error (T_s = {T_S_SWEEP:g} s)",
        "new figure (Lemma 6, Theorem 7)",
        {"": {"e1_0_deg": e1_0_deg, "t_conv_fixed_s": sw["conv_fixed"],
              "t_conv_finite_s": sw["conv_finite"],
              "t_within_xi_fixed_s": sw["region_fixed"],
              "bound_fixed_s": np.full(e1_0_deg.shape, bound),
              "region_bound_fixed_s": np.full(e1_0_deg.shape, bounds["region_bound_s"])}},
        {"T_s_s": T_S_SWEEP, "tol_e1_rad": cfg.tol_e1_rad, "horizon_s": cfg.t_end_s,
         "xi_rad": cfg.xi,
         "note": (f"Derived bounds ({_BOUND_SOURCE}): reaching s = 0 within T_s = "
                  f"{bounds['reaching_s']:.3g} s (Lemma 6 with μ = α_s), then |e1| ≤ ξ within "
                  f"{bounds['sliding_outside_s']:.3g} s more (Lemma 6 with T = T_s − T_e), then "
                  f"|e1| < tol within {bounds['inside_s']:.3g} s more: "
                  f"{bounds['region_bound_s']:.3g} s and {bound:.3g} s in total, whatever "
                  "e1(0). The finite-time NTSMC has no such bound.")})


def summarise_sweep(ctx: BuildContext) -> None:
    """``fixed_time_property``: the sweep's times, spreads and bounds (claims A3, T11)."""
    cfg = ctx.config
    sw = sweep_runs(ctx)
    cf, cn = optional_floats(sw["conv_fixed"]), optional_floats(sw["conv_finite"])
    cr = optional_floats(sw["region_fixed"])
    okf = [x for x in cf if x is not None]
    okn = [x for x in cn if x is not None]
    okr = [x for x in cr if x is not None]
    bound = sw["bounds"]["convergence_bound_s"]
    ctx.summary["fixed_time_property"] = {
        "T_s_s": T_S_SWEEP, "tol_e1_rad": cfg.tol_e1_rad, "xi_rad": cfg.xi,
        "bounds": dict(sw["bounds"]), "bound_s": bound,
        "bound_source": _BOUND_SOURCE,
        "e1_0_deg": sw["e1_0_deg"].tolist(), "t_conv_fixed_s": cf, "t_conv_finite_s": cn,
        "t_within_xi_fixed_s": cr,
        "max_t_conv_fixed_s": max(okf) if okf else None,
        "max_t_within_xi_fixed_s": max(okr) if okr else None,
        "spread_fixed_s": (max(okf) - min(okf)) if okf else None,
        "spread_finite_s": (max(okn) - min(okn)) if okn else None,
        "n_not_converged_fixed": cf.count(None), "n_not_converged_finite": cn.count(None),
        "fixed_within_bound": bool(okf) and len(okf) == len(cf) and max(okf) <= bound,
    }
