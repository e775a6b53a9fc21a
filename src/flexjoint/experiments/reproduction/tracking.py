"""Figs. 9-12: fixed-time vs finite-time NTSMC on the four scenarios of section 4.2.

The eight runs are simulated once, batched (:func:`tracking_runs`); each figure builder
then cuts its scenario out. Two readings of the paper's "initial value of the trajectory"
η0 are simulated: e1(0) = η0 (the plant at rest at 0 rad; the figures) and the plant
starting on the reference (e1(0) = 0; only summarised, for claims T4b and T9).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from flexjoint.analysis import metrics
from flexjoint.analysis.vibration import hotp_residual
from flexjoint.experiments._simulate import simulate_model as simulate
from flexjoint.experiments.reproduction._context import BuildContext, amplitude
from flexjoint.experiments.reproduction.config import (
    METHODS,
    PAPER_EQ58_EPS6,
    PAPER_OPT_TF_S,
    SCENARIOS,
    backend_for,
)
from flexjoint.experiments.reproduction.data import FigureData
from flexjoint.trajectories import HOTP

__all__ = ["TrackingRuns", "tracking_runs", "build_tracking_figure", "build_fig09_track_eta5_ts1",
           "build_fig10_track_eta5_ts2", "build_fig11_track_eta15_ts1",
           "build_fig12_track_eta15_ts2", "summarise_tracking", "summarise_integrator_check",
           "summarise_initial_condition_readings"]


@dataclass(frozen=True)
class TrackingRuns:
    """The batched runs of Figs. 9-12 (batch index = position in :data:`SCENARIOS`)."""

    keys: list[str]
    refs: list[HOTP]
    fixed_controllers: list
    fixed: Any
    finite: Any


def tracking_runs(ctx: BuildContext) -> TrackingRuns:
    """Both controllers on the four scenarios, plant at rest at 0 rad (computed once)."""
    def compute():
        cfg = ctx.config
        keys = list(SCENARIOS)
        etaf = math.radians(cfg.eta_f_deg)
        refs = [HOTP(PAPER_EQ58_EPS6, PAPER_OPT_TF_S, math.radians(SCENARIOS[k][0]), etaf)
                for k in keys]
        span = (0.0, cfg.t_end_s)
        ctrls = [ctx.fixed_time(SCENARIOS[k][1], "c1") for k in keys]
        fx = simulate(ctx.params, ctrls, refs, t_span=span, dt=cfg.dt_s, solver=ctx.backend)
        ctx.note("Figs. 9-12: finite-time runs", 0.35)
        fn = simulate(ctx.params, cfg.finite_time(), refs, t_span=span, dt=cfg.dt_s,
                      solver=ctx.backend)
        ctx.sources["tracking"] = (
            f"flexjoint.simulate ({ctx.backend}, dt = {cfg.dt_s:g} s) with "
            "FixedTimeNTSMC / FiniteTimeNTSMC (eq. 60 gains), plant at rest at "
            "0 rad (e1(0) = η0)")
        return TrackingRuns(keys, refs, ctrls, fx, fn)
    return ctx.cached("tracking", compute)


def build_tracking_figure(ctx: BuildContext, key: str) -> FigureData:
    """One of Figs. 9-12: angles in degrees, u [rad/s²], τ [N·m], s [rad/s]."""
    runs = tracking_runs(ctx)
    i = runs.keys.index(key)
    eta0, T_s = SCENARIOS[key]
    fx = runs.fixed
    cols = {"t_s": fx.t, "reference_deg": np.degrees(fx.reference[0, :, i])}
    for lab, r in (("fixed", runs.fixed), ("finite", runs.finite)):
        cols[f"theta_deg_{lab}"] = np.degrees(r.x[:, i, 2])
        cols[f"E_deg_{lab}"] = np.degrees(r.E[:, i])
        cols[f"e1_deg_{lab}"] = np.degrees(r.e1[:, i])
        cols[f"e2_deg_s_{lab}"] = np.degrees(r.e2[:, i])
        cols[f"u_rad_s2_{lab}"] = r.u[:, i]
        cols[f"tau_Nm_{lab}"] = r.tau[:, i]
        cols[f"s_rad_s_{lab}"] = r.s[:, i]
    cfg = ctx.config
    ctx.sources[key] = ctx.sources["tracking"]
    return FigureData(
        key, f"Tracking: η0 = {eta0:g}°, ηf = {cfg.eta_f_deg:g}°, T_s = {T_s:g} s",
        f"Figure {9 + i}", {"": cols},
        {"eta0_deg": eta0, "T_s_s": T_s, "t_f_s": PAPER_OPT_TF_S,
         "omega_rad_s": ctx.params.omega, "J_m": ctx.params.J_m,
         "note": (f"Integrator {cfg.method}, dt = {cfg.dt_s:g} s. Once e1 ≈ 0 the "
                  "finite-time law (fractional powers sig(e1)^0.2, sig(e2)^0.3, infinite "
                  "gain at 0) chatters or sticks at an offset in u depending on the "
                  "integrator (see integrator_check in summary.json); the convergence "
                  "times do not depend on it.")})


def build_fig09_track_eta5_ts1(ctx: BuildContext) -> FigureData:
    """Fig. 9: η0 = 5°, T_s = 1 s."""
    return build_tracking_figure(ctx, "fig09_track_eta5_ts1")


def build_fig10_track_eta5_ts2(ctx: BuildContext) -> FigureData:
    """Fig. 10: η0 = 5°, T_s = 2 s."""
    return build_tracking_figure(ctx, "fig10_track_eta5_ts2")


def build_fig11_track_eta15_ts1(ctx: BuildContext) -> FigureData:
    """Fig. 11: η0 = 15°, T_s = 1 s."""
    return build_tracking_figure(ctx, "fig11_track_eta15_ts1")


def build_fig12_track_eta15_ts2(ctx: BuildContext) -> FigureData:
    """Fig. 12: η0 = 15°, T_s = 2 s."""
    return build_tracking_figure(ctx, "fig12_track_eta15_ts2")


def _planned_residual(ctx: BuildContext, eta0_deg: float) -> float:
    """Residual of the plan itself (motor exactly on ϑ̃ from rest at η0, eq. 17) [rad]."""
    etaf = math.radians(ctx.config.eta_f_deg)
    return float(hotp_residual(PAPER_EQ58_EPS6, PAPER_OPT_TF_S, ctx.params.omega)) * abs(
        etaf - math.radians(eta0_deg))


def summarise_tracking(ctx: BuildContext) -> None:
    """``tracking``: per scenario and controller the times, peaks and residual of Figs. 9-12."""
    cfg = ctx.config
    runs = tracking_runs(ctx)
    t = runs.fixed.t
    after = t >= PAPER_OPT_TF_S
    first = t <= 0.1
    out: dict[str, Any] = {}
    for i, k in enumerate(runs.keys):
        eta0, T_s = SCENARIOS[k]
        row: dict[str, Any] = {"eta0_deg": eta0, "T_s_s": T_s,
                               "planned_residual_amplitude_rad": _planned_residual(ctx, eta0)}
        for lab, r in (("fixed", runs.fixed), ("finite", runs.finite)):
            row[lab] = {
                "e1_convergence_time_s": metrics.convergence_time(t, r.e1[:, i],
                                                                  cfg.tol_e1_rad),
                "e2_convergence_time_s": metrics.first_time_below(t, r.e2[:, i],
                                                                  cfg.tol_e2_rad_s),
                "s_reaching_time_s": metrics.reaching_time(t, r.s[:, i], cfg.tol_s),
                "s_reaching_time_coarse_s": metrics.reaching_time(t, r.s[:, i],
                                                                  10 * cfg.tol_s),
                "e1_within_xi_time_s": metrics.first_time_below(t, r.e1[:, i], cfg.xi),
                "peak_abs_u_rad_s2": float(np.max(np.abs(r.u[:, i]))),
                "peak_abs_tau_Nm": float(np.max(np.abs(r.tau[:, i]))),
                "peak_abs_tau_first_0p1s_Nm": float(np.max(np.abs(r.tau[first, i]))),
                "residual_amplitude_E_after_tf_rad": amplitude(r.E[after, i]),
                "final_abs_e1_rad": float(abs(r.e1[-1, i])),
                "final_abs_e2_rad_s": float(abs(r.e2[-1, i])),
            }
        out[k] = row
    ctx.summary["tracking"] = out
    ctx.summary["tracking_dt_s"] = float(runs.fixed.metadata["dt_s"])


def summarise_integrator_check(ctx: BuildContext) -> None:
    """``integrator_check``: the same runs with the other backend (control held over each
    step vs evaluated inside the RK4 stages), so that no number of the claims table is an
    artefact of integrating the non-Lipschitz control laws."""
    cfg = ctx.config
    runs = tracking_runs(ctx)
    other = backend_for(next(m for m in METHODS if m != cfg.method), True)
    ctx.note("Figs. 9-12: integrator cross-check", 0.45)
    span = (0.0, cfg.t_end_s)
    check: dict[str, Any] = {"primary": cfg.method, "primary_backend": ctx.backend,
                             "other": other, "scenarios": runs.keys}
    worst = 0.0
    for lab, ctrl, base in (("fixed", runs.fixed_controllers, runs.fixed),
                            ("finite", cfg.finite_time(), runs.finite)):
        alt = simulate(ctx.params, ctrl, runs.refs, t_span=span, dt=cfg.dt_s, solver=other)
        a = np.asarray(metrics.convergence_time(base.t, base.e1, cfg.tol_e1_rad), float)
        b = np.asarray(metrics.convergence_time(alt.t, alt.e1, cfg.tol_e1_rad), float)
        check[lab] = {"primary_s": [None if not math.isfinite(v) else float(v) for v in a],
                      "other_s": [None if not math.isfinite(v) else float(v) for v in b],
                      "final_abs_u_primary_rad_s2": np.abs(base.u[-1]).tolist(),
                      "final_abs_u_other_rad_s2": np.abs(alt.u[-1]).tolist()}
        both = np.isfinite(a) & np.isfinite(b)
        if np.any(np.isfinite(a) != np.isfinite(b)):
            worst = math.inf
        elif np.any(both):
            worst = max(worst, float(np.max(np.abs(a[both] - b[both]))))
    check["max_abs_difference_s"] = None if not math.isfinite(worst) else worst
    ctx.summary["integrator_check"] = check
    ctx.sources["integrator_check"] = (f"flexjoint.simulate method={other!r} vs "
                                       f"{ctx.backend!r}")


def summarise_initial_condition_readings(ctx: BuildContext) -> None:
    """``initial_condition_readings``: residual amplitude of E after t_f under both readings
    of η0 (e1(0) = η0 from rest at 0 rad, as in the figures; or starting on the reference,
    e1(0) = 0), for both controllers (claims T4b, T9)."""
    cfg = ctx.config
    runs = tracking_runs(ctx)
    span = (0.0, cfg.t_end_s)
    on_fx = simulate(ctx.params, runs.fixed_controllers, runs.refs, t_span=span, dt=cfg.dt_s,
                     initial_condition="on_reference", solver=ctx.backend)
    on_fn = simulate(ctx.params, cfg.finite_time(), runs.refs, t_span=span, dt=cfg.dt_s,
                     initial_condition="on_reference", solver=ctx.backend)
    after = runs.fixed.t >= PAPER_OPT_TF_S
    out: dict[str, Any] = {"readings": {
        "rest_at_zero": "plant at rest at 0 rad, reference from η0: e1(0) = η0 (Figs. 9-12)",
        "on_reference": "plant at rest on the reference ϑ̃(0) = η0: e1(0) = 0"},
        "scenarios": {}}
    for i, k in enumerate(runs.keys):
        row: dict[str, Any] = {"planned_residual_amplitude_rad":
                               _planned_residual(ctx, SCENARIOS[k][0])}
        for reading, (rf, rn) in (("rest_at_zero", (runs.fixed, runs.finite)),
                                  ("on_reference", (on_fx, on_fn))):
            row[reading] = {"fixed": amplitude(rf.E[after, i]),
                            "finite": amplitude(rn.E[after, i])}
        out["scenarios"][k] = row
    ctx.summary["initial_condition_readings"] = out
    ctx.sources["initial_condition_readings"] = (
        f"flexjoint.simulate ({ctx.backend}, x0='rest_at_zero' and x0='on_reference')")
