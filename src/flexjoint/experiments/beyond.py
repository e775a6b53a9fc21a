"""Beyond the paper as data: planner comparison, sensitivity, torque, Monte Carlo summary.

Every planner of the package on the same move and plant: the paper's HOTP (its PSO
optimum, and the best ε6 at the comparison duration), quintic, cubic, flatness-based,
ZV/ZVD/EI-shaped (step, and quintic/cubic shortened so that the shaped plan lasts the same
t_f), zero-residual and robust polynomial families and a PSO min-max plan for a ±10 %
frequency band. Residuals are exact (closed forms, eq. 17 model); peak torque is the exact
ideal torque of :func:`flexjoint.analysis.robustness.ideal_torque` (nominal nonlinear plant, eq. 18
command). No I/O: the CLI and the report format these dicts.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from flexjoint.analysis.robustness import (
    minimum_duration,
    peak_ideal_torque,
    plan_transform,
    sensitivity_curve,
    worst_case_plan,
)
from flexjoint.errors import InvalidParameterError, InvalidTypeError, check_positive, check_real
from flexjoint.models.params import JointParams
from flexjoint.trajectories.base import Trajectory
from flexjoint.trajectories.families import (
    hotp_decomposition,
    quintic_zero_durations,
    zero_residual_plan,
)
from flexjoint.trajectories.flatness import FlatnessTrajectory
from flexjoint.trajectories.polynomial import HOTP, Cubic, quintic
from flexjoint.trajectories.shaping import ShapedTrajectory, Step, make_shaper

__all__ = [
    "DEFAULT_MOVE_DEG",
    "PAPER_OPTIMUM",
    "PLANNER_NAMES",
    "make_planner",
    "make_planners",
    "comparison_table",
    "sensitivity_data",
    "torque_vs_duration",
    "equal_torque_durations",
    "hotp_limits",
    "beyond_summary",
]

#: move of section 4.1 Case 1 [deg]
DEFAULT_MOVE_DEG = (10.0, 45.0)
#: the paper's PSO optimum (ε6, t_f [s]) (section 4.1)
PAPER_OPTIMUM = (0.0039761, 2.928)

PLANNER_NAMES = (
    "hotp-paper", "hotp-best", "quintic", "cubic", "flatness",
    "zv-step", "zvd-step", "ei-step", "zv-quintic", "zvd-quintic", "ei-quintic", "zvd-cubic",
    "zero-residual-7", "robust-9", "minimax-9",
)

_DESCRIPTIONS = {
    "hotp-paper": "paper's PSO optimum HOTP (ε6 = 0.0039761, t_f = 2.928 s, own duration)",
    "hotp-best": "HOTP with the best ε6 in [0, 1] at this t_f (PSO)",
    "quintic": "quintic 10τ³ − 15τ⁴ + 6τ⁵ (HOTP ε6 = 0)",
    "cubic": "cubic spline 3τ² − 2τ³ of ref. [10]",
    "flatness": "flatness-based: degree-9 link plan, exact inverse dynamics",
    "zv-step": "ZV-shaped step (duration = shaper only)",
    "zvd-step": "ZVD-shaped step",
    "ei-step": "EI-shaped step (Vtol 5 %)",
    "zv-quintic": "ZV-shaped quintic, same total duration",
    "zvd-quintic": "ZVD-shaped quintic, same total duration",
    "ei-quintic": "EI-shaped quintic, same total duration",
    "zvd-cubic": "ZVD-shaped cubic, same total duration",
    "zero-residual-7": "degree-7 family, residual cancelled at ω",
    "robust-9": "degree-9 family, residual and dF/dω cancelled at ω",
    "minimax-9": "degree-9 family, PSO min of max residual over ω ± 10 %",
}


def make_planner(name: str, t_f: float, params: JointParams, eta0: float, etaf: float, *,
                 rng: int = 0, pso_iterations: int = 100) -> Trajectory:
    """One planner by name (see :data:`PLANNER_NAMES`); angles in rad, t_f in s.

    Shaped quintic/cubic plans use a base of duration ``t_f − shaper duration`` so that the
    shaped plan lasts ``t_f`` (equal-duration comparison); the shaped steps last only the
    shaper's duration. ``rng`` seeds the PSO-based planners.
    """
    if not isinstance(params, JointParams):
        raise InvalidTypeError(f"params must be a JointParams, got {type(params).__name__}")
    t_f = check_positive("t_f", t_f, unit="s")
    eta0 = check_real("eta0", eta0)
    etaf = check_real("etaf", etaf)
    w = params.omega
    if name == "hotp-paper":
        return HOTP(PAPER_OPTIMUM[0], PAPER_OPTIMUM[1], eta0, etaf)
    if name == "hotp-best":
        from flexjoint.analysis.vibration import hotp_residual
        from flexjoint.optimize.pso import pso

        res = pso(lambda x: hotp_residual(x[:, 0], t_f, w), [(0.0, 1.0)],
                  iterations=pso_iterations, rng=rng)
        return HOTP(float(res.best_position[0]), t_f, eta0, etaf)
    if name == "quintic":
        return quintic(t_f, eta0, etaf)
    if name == "cubic":
        return Cubic(t_f, eta0, etaf)
    if name == "flatness":
        return FlatnessTrajectory(t_f, eta0, etaf, params=params)
    if name.endswith("-step") and name.split("-")[0] in ("zv", "zvd", "ei"):
        return ShapedTrajectory(Step(eta0, etaf), make_shaper(name.split("-")[0], w))
    if name in ("zv-quintic", "zvd-quintic", "ei-quintic", "zvd-cubic"):
        kind, base = name.split("-")
        sh = make_shaper(kind, w)
        t_base = t_f - sh.duration
        if t_base <= 0.0:
            raise InvalidParameterError(
                f"t_f={t_f!r} s is shorter than the {kind.upper()} shaper ({sh.duration:.4g} s)"
                f"; use t_f > {sh.duration:.4g} s for {name}"
            )
        b = quintic(t_base, eta0, etaf) if base == "quintic" else Cubic(t_base, eta0, etaf)
        return ShapedTrajectory(b, sh)
    if name == "zero-residual-7":
        return zero_residual_plan(t_f, w, degree=7).trajectory(eta0, etaf)
    if name == "robust-9":
        return zero_residual_plan(t_f, w, robust=True).trajectory(eta0, etaf)
    if name == "minimax-9":
        return worst_case_plan(t_f, (0.9 * w, 1.1 * w), degree=9, rng=rng,
                               iterations=2 * pso_iterations).trajectory(eta0, etaf)
    raise InvalidParameterError(
        f"planner must be one of {', '.join(PLANNER_NAMES)}, got {name!r}"
    )


def make_planners(t_f: float, params: JointParams, eta0: float, etaf: float, *,
                  names=PLANNER_NAMES, rng: int = 0) -> dict[str, Trajectory]:
    """All planners (those that exist at this t_f) by name (cached: PSO-based planners are
    designed once per set of arguments)."""
    return dict(_planners_cached(float(t_f), params, float(eta0), float(etaf), tuple(names),
                                 int(rng)))


@functools.lru_cache(maxsize=16)
def _planners_cached(t_f, params, eta0, etaf, names, rng):
    out = {}
    for n in names:
        try:
            out[n] = make_planner(n, t_f, params, eta0, etaf, rng=rng)
        except InvalidParameterError:
            if n not in ("zv-quintic", "zvd-quintic", "ei-quintic", "zvd-cubic"):
                raise
    return out


def _fin(v: float) -> float | None:
    return float(v) if np.isfinite(v) else None


def comparison_table(t_f: float = 3.0, params: JointParams | None = None, *,
                     eta0: float | None = None, etaf: float | None = None,
                     names=PLANNER_NAMES, rng: int = 0) -> list[dict[str, Any]]:
    """One row per planner: duration, residual at ω and at ω(1 ± 10 %), peak torque.

    Residuals are given normalised (per unit move) and in rad for the move; the peak ideal
    torque is ``None`` (unbounded) for shaped steps.
    """
    params = JointParams.paper() if params is None else params
    eta0 = math.radians(DEFAULT_MOVE_DEG[0]) if eta0 is None else eta0
    etaf = math.radians(DEFAULT_MOVE_DEG[1]) if etaf is None else etaf
    delta = abs(etaf - eta0)
    w = params.omega
    rows = []
    for name, tr in make_planners(t_f, params, eta0, etaf, names=names, rng=rng).items():
        f = np.abs(plan_transform(tr, w * np.array([1.0, 0.9, 1.1])))
        band = np.abs(plan_transform(tr, w * np.linspace(0.9, 1.1, 81))).max()
        row = {
            "planner": name,
            "description": _DESCRIPTIONS[name],
            "duration_s": tr.t_f,
            "residual_nominal_normalised": float(f[0]),
            "residual_minus10_normalised": float(f[1]),
            "residual_plus10_normalised": float(f[2]),
            "residual_band10_max_normalised": float(band),
            "residual_nominal_rad": float(f[0] * delta),
            "residual_minus10_rad": float(f[1] * delta),
            "residual_plus10_rad": float(f[2] * delta),
            "peak_torque_Nm": _fin(peak_ideal_torque(tr, params)),
        }
        if isinstance(tr, HOTP):
            row["eps6"] = tr.eps6
        if isinstance(tr, ShapedTrajectory):
            row["shaper_duration_s"] = tr.shaper.duration
            row["base_duration_s"] = tr.base.t_f
        rows.append(row)
    return rows


def sensitivity_data(t_f: float = 3.0, params: JointParams | None = None, *,
                     eta0: float | None = None, etaf: float | None = None, n: int = 121,
                     names=PLANNER_NAMES, rng: int = 0) -> dict[str, Any]:
    """Normalised residual vs relative frequency error −30 % .. +30 % for every planner."""
    params = JointParams.paper() if params is None else params
    eta0 = math.radians(DEFAULT_MOVE_DEG[0]) if eta0 is None else eta0
    etaf = math.radians(DEFAULT_MOVE_DEG[1]) if etaf is None else etaf
    d = np.linspace(-0.3, 0.3, n)
    curves = {}
    for name, tr in make_planners(t_f, params, eta0, etaf, names=names, rng=rng).items():
        curves[name] = sensitivity_curve(tr, params.omega, d)[1].tolist()
    return {"frequency_error": d.tolist(), "residual_normalised": curves, "t_f_s": t_f,
            "omega_rad_s": params.omega}


_TORQUE_PLANNERS = ("hotp-eps6-paper", "quintic", "cubic", "flatness", "zvd-quintic",
                    "zero-residual-7", "robust-9")


def torque_vs_duration(params: JointParams | None = None, *, t_f=None,
                       eta0: float | None = None, etaf: float | None = None,
                       names=_TORQUE_PLANNERS) -> dict[str, Any]:
    """Peak ideal torque [N·m] vs duration for several planners (None where undefined).

    ``"hotp-eps6-paper"`` is the HOTP with the paper's ε6 = 0.0039761 at each duration.
    """
    params = JointParams.paper() if params is None else params
    eta0 = math.radians(DEFAULT_MOVE_DEG[0]) if eta0 is None else eta0
    etaf = math.radians(DEFAULT_MOVE_DEG[1]) if etaf is None else etaf
    grid = np.linspace(1.0, 5.0, 17) if t_f is None else np.asarray(t_f, dtype=float)
    out: dict[str, list[float | None]] = {}
    for name in names:
        vals: list[float | None] = []
        for tf in grid:
            try:
                if name == "hotp-eps6-paper":  # the paper's ε6 at every duration
                    tr = HOTP(PAPER_OPTIMUM[0], float(tf), eta0, etaf)
                else:
                    tr = make_planner(name, float(tf), params, eta0, etaf)
            except InvalidParameterError:
                vals.append(None)
                continue
            vals.append(_fin(peak_ideal_torque(tr, params, n=2001)))
        out[name] = vals
    return {"t_f_s": grid.tolist(), "peak_torque_Nm": out}


def equal_torque_durations(params: JointParams | None = None, *, torque_limit: float | None = None,
                           tol: float = 1e-3, eta0: float | None = None,
                           etaf: float | None = None, rng: int = 0,
                           iterations: int = 60) -> dict[str, Any]:
    """Shortest duration of each planner with residual <= tol and peak torque <= limit.

    The default limit is the peak ideal torque of the quintic at t_f = 3 s (so every
    planner is compared at the same torque budget). HOTP: PSO over (ε6, t_f) (H1's PSO).
    """
    params = JointParams.paper() if params is None else params
    eta0 = math.radians(DEFAULT_MOVE_DEG[0]) if eta0 is None else eta0
    etaf = math.radians(DEFAULT_MOVE_DEG[1]) if etaf is None else etaf
    if torque_limit is None:
        torque_limit = peak_ideal_torque(quintic(3.0, eta0, etaf), params)
    factories: dict[str, Callable[[float], Trajectory]] = {
        "quintic": lambda tf: quintic(tf, eta0, etaf),
        "flatness": lambda tf: FlatnessTrajectory(tf, eta0, etaf, params=params),
        "zero-residual-7": lambda tf: make_planner("zero-residual-7", tf, params, eta0, etaf),
        "robust-9": lambda tf: make_planner("robust-9", tf, params, eta0, etaf),
        "zvd-quintic": lambda tf: make_planner("zvd-quintic", tf, params, eta0, etaf),
    }
    rows = [minimum_duration("hotp", params, eta0=eta0, etaf=etaf, torque_limit=torque_limit,
                             tol=tol, t_range=(0.5, 6.0), rng=rng, iterations=iterations)
            .to_dict()]
    for name, fac in factories.items():
        def planner(tf, fac=fac):
            try:
                return fac(tf)
            except InvalidParameterError:
                return Step(eta0, etaf)  # infeasible marker (unbounded torque)

        r = minimum_duration(planner, params, eta0=eta0, etaf=etaf, torque_limit=torque_limit,
                             tol=tol, t_range=(0.5, 6.0)).to_dict()
        r["planner"] = name
        rows.append(r)
    return {"torque_limit_Nm": torque_limit, "tol_normalised": tol, "rows": rows}


def hotp_limits(params: JointParams | None = None, *, t_f: float = 3.0) -> dict[str, Any]:
    """What the paper's single ε6 can do: perpendicularity check and the zero durations."""
    params = JointParams.paper() if params is None else params
    w = params.omega
    beta = w * np.linspace(0.2, 6.0, 400)
    from flexjoint.analysis.vibration import residual_transform

    rot = np.exp(0.5j * beta)
    fq = residual_transform(np.array([0, 0, 0, 10.0, -15.0, 6.0]), beta) * rot
    f6 = residual_transform(np.array([0, 0, 0, -1.0, 3.0, -3.0, 1.0]), beta) * rot
    rq, r6 = hotp_decomposition(w * t_f)
    return {
        "max_abs_imag_quintic_rotated": float(np.abs(fq.imag).max()),
        "max_abs_real_eps6_rotated": float(np.abs(f6.real).max()),
        "quintic_zero_durations_s": quintic_zero_durations(w, 5.0).tolist(),
        "best_eps6_at_t_f": 0.0,
        "residual_quintic_at_t_f": float(abs(rq)),
        "residual_slope_per_eps6_sq_at_t_f": float(r6**2),
        "t_f_s": t_f,
    }


def beyond_summary(quick: bool = True, *, t_f: float = 3.0, seed: int = 0,
                   progress: Callable[[str, float], None] | None = None) -> dict[str, Any]:
    """Everything the report's "Beyond the paper" section shows, as JSON-ready data.

    ``quick``: comparison table, sensitivity table (13 errors), HOTP limits and a 20-sample
    Monte Carlo (dt 2 ms) in about a second; otherwise also peak torque vs t_f, the
    equal-torque durations and a 120-sample Monte Carlo (~10 s). The closing study uses
    ``flexjoint montecarlo`` with 1,000 samples. ``progress(stage, fraction)`` is called as
    each part starts (fraction 0..1).
    """
    from flexjoint.studies.montecarlo import MonteCarloConfig, run_montecarlo

    note = progress or (lambda stage, frac: None)
    params = JointParams.paper()
    note("planner comparison", 0.0)
    sens = sensitivity_data(t_f, params, n=13, rng=seed)
    errs = sens["frequency_error"]
    sens_rows = [{"planner": name, **{f"{100 * e:+.0f}%": v for e, v in zip(errs, curve,
                                                                            strict=True)}}
                 for name, curve in sens["residual_normalised"].items()]
    out: dict[str, Any] = {
        "move_deg": list(DEFAULT_MOVE_DEG), "t_f_s": t_f, "params": params.to_dict(),
        "table": comparison_table(t_f, params, rng=seed),
        "sensitivity_normalised": sens_rows,
        "hotp_limits": hotp_limits(params, t_f=t_f),
    }
    if not quick:
        note("peak torque vs duration", 0.13)
        tv = torque_vs_duration(params)
        out["peak_torque_vs_duration_Nm"] = [
            {"t_f_s": tf, **{n: v[i] for n, v in tv["peak_torque_Nm"].items()}}
            for i, tf in enumerate(tv["t_f_s"])]
        note("equal-torque durations", 0.16)
        out["equal_torque"] = equal_torque_durations(params, rng=seed, iterations=40)
    note("Monte Carlo", 0.45)
    # integrator "rk4": the report's Monte Carlo keeps its published numbers (the scheme of
    # the studies before issue 13; `flexjoint montecarlo` defaults to simulate's auto choice)
    cfg = (MonteCarloConfig(n_samples=20, dt=2e-3, chunk_size=20, integrator="rk4") if quick
           else MonteCarloConfig(n_samples=120, dt=1e-3, chunk_size=120, integrator="rk4"))
    mc = run_montecarlo(cfg, params=params, seed=seed,
                        progress=lambda done, total: note("Monte Carlo",
                                                          0.45 + 0.5 * done / max(total, 1)))
    note("Monte Carlo summary", 0.97)
    rows = []
    for ctrl, metrics in mc.summary().items():
        for mname, stats in metrics.items():
            if mname in ("diverged", "fallback"):
                continue
            rows.append({"controller": ctrl, "metric": mname,
                         **{k: stats.get(k) for k in ("p5", "p50", "p95", "max", "n_valid")}})
    out["montecarlo"] = {"n_samples": cfg.n_samples, "seed": seed, "spread": cfg.spread,
                         "distribution": cfg.distribution, "dt_s": cfg.dt, "x0": cfg.x0,
                         # the study's controller model: each controller's own sample time
                         "sample_time_s": {c: it["sample_time_s"]
                                           for c, it in mc.integrators.items()},
                         "reference": mc.reference["repr"],
                         "diverged": {c: m["diverged"]["count"]
                                      for c, m in mc.summary().items()},
                         "summary": rows, "histograms": mc.histograms()}
    return out
