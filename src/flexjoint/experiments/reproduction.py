"""Everything behind ``flexjoint reproduce``: the paper's simulation figures as data.

:func:`run_reproduction` computes, without any I/O, the data of every simulation figure
of Guan et al. (Figs. 3-12), the fixed-time property sweep (convergence time versus
initial error for both controllers, with the derived bound), the scalar results the
report quotes, and the claims table (paper value beside the flexjoint value, with a
verdict). The presentation layer (:mod:`flexjoint.plotting`, :mod:`flexjoint.report`,
``flexjoint.cli.reproduce``) turns the returned :class:`ReproductionData` into files.

Data sources
------------
Where a sibling module of the package provides a piece (section-4.1 experiments, PSO,
controllers, simulator) it is used when importable; otherwise a self-contained
implementation built on the public foundation (:class:`~flexjoint.JointParams`,
:class:`~flexjoint.HOTP`, :func:`~flexjoint.hotp_residual`, :func:`~flexjoint.dynamics`)
is used. ``ReproductionData.sources`` records which one produced each piece.

Conventions: SI units and radians throughout; degrees appear only in column names
ending in ``_deg``. Every random number comes from ``numpy.random.default_rng(seed)``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._math import sig, smooth_sign
from ..errors import check_int, check_positive, check_real
from ..params import JointParams
from ..plant import dynamics
from ..trajectories import HOTP, Cubic
from ..vibration import cubic_residual, hotp_residual

__all__ = [
    "ReproductionConfig",
    "FigureData",
    "Claim",
    "ReproductionData",
    "run_reproduction",
    "FIGURE_KEYS",
    "fe1",
    "fe1_derivative",
    "fe1_literal",
    "settling_time",
]

#: paper values quoted in the claims table (section 4)
PAPER_OPT_TF_S = 2.928
PAPER_OPT_EPS6 = 0.0039761
PAPER_EQ58_EPS6 = 4.2146e-3
TABLE2 = ((0.56, 1.0), (1.87, 0.05), (2.928, 0.0039761), (3.67, 0.01))  # (t_f [s], ε6)

#: order of the figures in the report, with the number of panels each must have
FIGURE_KEYS: dict[str, int] = {
    "fig03_fe1": 1,
    "fig04_fe1_derivative": 1,
    "fig05_hotp_case1": 3,
    "fig06_hotp_case2": 3,
    "fig07_hotp_vs_cubic": 3,
    "fig08_pso_residual": 3,
    "fig09_track_eta5_ts1": 6,
    "fig10_track_eta5_ts2": 6,
    "fig11_track_eta15_ts1": 6,
    "fig12_track_eta15_ts2": 6,
    "fixed_time_property": 1,
}

#: the four tracking scenarios of section 4.2: figure key -> (η0 [deg], T_s [s])
SCENARIOS: dict[str, tuple[float, float]] = {
    "fig09_track_eta5_ts1": (5.0, 1.0),
    "fig10_track_eta5_ts2": (5.0, 2.0),
    "fig11_track_eta15_ts1": (15.0, 1.0),
    "fig12_track_eta15_ts2": (15.0, 2.0),
}


# --------------------------------------------------------------------------- config
@dataclass(frozen=True)
class ReproductionConfig:
    """Settings of one reproduction run (SI units).

    Parameters
    ----------
    quick : bool
        Coarser time step, shorter horizon, fewer sweep points and PSO iterations
        (for tests); the same files and panels are produced.
    seed : int
        Seed of the PSO generator (recorded in the report).
    link_length_m : float or None
        Link length L [m] used to convert link angles to tip displacements in mm
        (``mm = 1000 · L · rad``, small-angle arc length). ``None``: the paper's mm
        figures cannot be checked and are reported as such.
    """

    quick: bool = False
    seed: int = 2024
    link_length_m: float | None = None
    dt_s: float = field(default=0.0)
    t_end_s: float = field(default=0.0)
    n_sweep: int = field(default=0)
    pso_particles: int = 50
    pso_iterations: int = field(default=0)
    tol_e1_rad: float = 1e-3
    tol_s: float = 1e-3
    eta_f_deg: float = 45.0
    # fixed-time NTSMC gains of section 4.2 (alpha, xi, T_e, alpha_s)
    alpha: float = 0.6
    xi: float = 0.55
    T_e_s: float = 0.3
    alpha_s: float = 0.1
    # finite-time NTSMC gains of eq. 60
    q1: float = 70.0
    q2: float = 90.0
    alpha1: float = 0.2
    alpha2: float = 0.3
    kappa1: float = 3.0
    kappa2: float = 1.0
    sign_omega: float = 30.0

    def __post_init__(self) -> None:
        q = bool(self.quick)
        object.__setattr__(self, "quick", q)
        object.__setattr__(self, "seed", check_int("seed", self.seed, minimum=0))
        if self.link_length_m is not None:
            object.__setattr__(self, "link_length_m",
                               check_positive("link_length_m", self.link_length_m, unit="m"))
        defaults = {"dt_s": 2e-3 if q else 5e-4, "t_end_s": 5.0 if q else 6.0,
                    "n_sweep": 4 if q else 16, "pso_iterations": 15 if q else 60}
        for name, default in defaults.items():
            if not getattr(self, name):
                object.__setattr__(self, name, default)
        object.__setattr__(self, "dt_s", check_positive("dt_s", self.dt_s, unit="s"))
        object.__setattr__(self, "t_end_s", check_positive("t_end_s", self.t_end_s, unit="s"))
        object.__setattr__(self, "n_sweep", check_int("n_sweep", self.n_sweep, minimum=2))
        object.__setattr__(self, "pso_particles",
                           check_int("pso_particles", self.pso_particles, minimum=2))
        object.__setattr__(self, "pso_iterations",
                           check_int("pso_iterations", self.pso_iterations, minimum=2))
        for name in ("tol_e1_rad", "tol_s", "T_e_s", "q1", "q2", "kappa1", "kappa2",
                     "sign_omega"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))
        for name in ("alpha", "alpha_s", "alpha1", "alpha2"):
            v = check_real(name, getattr(self, name))
            if not 0.0 < v < 1.0:
                from ..errors import InvalidParameterError

                raise InvalidParameterError(f"{name} must lie in (0, 1), got {v!r}")
        object.__setattr__(self, "xi", check_positive("xi", self.xi))
        object.__setattr__(self, "eta_f_deg", check_real("eta_f_deg", self.eta_f_deg))

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class FigureData:
    """The data behind one figure: named tables of equal-length columns.

    ``tables`` maps a table name to ``{column: 1-D array}``; each table becomes one CSV
    file (``<key>.csv`` for a single table, ``<key>_<name>.csv`` otherwise).
    """

    key: str
    title: str
    paper_ref: str
    tables: dict[str, dict[str, np.ndarray]]
    meta: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Claim:
    """One quantitative statement of the paper beside what flexjoint measures."""

    id: str
    where: str
    claim: str
    paper: str
    flexjoint: str
    verdict: str  # "reproduced" | "differs" | "cannot be checked"
    detail: str = ""

    def to_dict(self) -> dict[str, str]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class ReproductionData:
    """Everything :func:`run_reproduction` computed (no I/O performed)."""

    config: ReproductionConfig
    params: JointParams
    figures: dict[str, FigureData]
    summary: dict[str, Any]
    claims: list[Claim]
    sources: dict[str, str]
    timings_s: dict[str, float]

    def to_dict(self) -> dict[str, Any]:
        return {
            "config": self.config.to_dict(),
            "params": self.params.to_dict(),
            "summary": self.summary,
            "claims": [c.to_dict() for c in self.claims],
            "sources": dict(self.sources),
            "timings_s": dict(self.timings_s),
        }


# --------------------------------------------------------------------------- f_e1
def _fe1_coefficients(alpha: float, xi: float) -> tuple[float, float]:
    """Coefficients (a, b) of the inner branch ``a·sig(e)^(2−α) + b·e·ξ^|e|`` of eq. 50.

    Chosen so that f_e1 and its derivative are continuous at ``|e| = ξ`` for any
    ``α, ξ``: ``b = ξ^(−α−ξ)/D``, ``a = (−α/ξ − ln ξ)/D``, ``D = 1 − α − ξ ln ξ``.
    For ``ξ = α`` they reduce to the paper's printed ``(−1 − ln ξ)/D`` and ``ξ^(−2α)/D``.
    """
    d = 1.0 - alpha - xi * math.log(xi)
    return (-alpha / xi - math.log(xi)) / d, xi ** (-alpha - xi) / d


def fe1(e1, alpha: float, xi: float):
    """Switching function f_e1 of eq. 50 (C¹ corrected coefficients), vectorised.

    ``sig(e1)^(1−α)`` for ``|e1| > ξ``; ``a·sig(e1)^(2−α) + b·e1·ξ^|e1|`` inside.
    """
    a, b = _fe1_coefficients(alpha, xi)
    e = np.asarray(e1, dtype=float)
    ae = np.abs(e)
    inner = a * sig(e, 2.0 - alpha) + b * e * xi**ae
    outer = sig(e, 1.0 - alpha)
    return np.where(ae <= xi, inner, outer)


def fe1_derivative(e1, e2, alpha: float, xi: float):
    """Time derivative of :func:`fe1` along ``ė1 = e2`` (eq. 51, corrected), vectorised."""
    a, b = _fe1_coefficients(alpha, xi)
    e = np.asarray(e1, dtype=float)
    ae = np.abs(e)
    inner = a * (2.0 - alpha) * ae ** (1.0 - alpha) + b * xi**ae * (1.0 + ae * math.log(xi))
    safe = np.where(ae > xi, ae, 1.0)
    outer = (1.0 - alpha) * safe ** (-alpha)
    return np.where(ae <= xi, inner, outer) * np.asarray(e2, dtype=float)


def fe1_literal(e1, alpha: float, xi: float):
    """Eq. 50 exactly as printed (coefficients ``(−1−ln ξ)/D`` and ``ξ^(−2α)/D``).

    Continuous at ``|e1| = ξ`` only when ``ξ = α``; shown beside :func:`fe1` in Fig. 3.
    """
    d = 1.0 - alpha - xi * math.log(xi)
    a, b = (-1.0 - math.log(xi)) / d, xi ** (-2.0 * alpha) / d
    e = np.asarray(e1, dtype=float)
    ae = np.abs(e)
    return np.where(ae <= xi, a * sig(e, 2.0 - alpha) + b * e * xi**ae, sig(e, 1.0 - alpha))


# --------------------------------------------------------------------------- helpers
def settling_time(t, y, tol: float) -> float | None:
    """First time after which ``|y| <= tol`` for good; ``None`` if not settled by ``t[-1]``.

    ``y`` may have a leading batch axis (time last); returns a list then.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if y.ndim > 1:
        return [settling_time(t, row, tol) for row in y]
    outside = np.nonzero(np.abs(y) > tol)[0]
    if outside.size == 0:
        return float(t[0])
    last = int(outside[-1])
    if last >= t.size - 1:
        return None
    return float(t[last + 1])


def _amplitude(y) -> float:
    """Half peak-to-peak of a signal [same unit]."""
    y = np.asarray(y, dtype=float)
    return 0.5 * float(np.max(y) - np.min(y))


def _pso(objective, bounds, *, n_particles, n_iterations, rng):
    """Vectorised global-best PSO with the paper's schedule (w 0.8 -> 0.4, c1 = c2 = 2).

    Velocity update of eq. 57 as intended: ``v ← w v + c1 r1 (p_i − x) + c2 r2 (g − x)``;
    positions are clipped to the bounds (velocity zeroed on the clipped components).
    Returns (best position, best cost, best cost per iteration incl. the initial swarm,
    global-best position per iteration).
    """
    lo = np.array([b[0] for b in bounds])
    hi = np.array([b[1] for b in bounds])
    x = lo + (hi - lo) * rng.random((n_particles, lo.size))
    v = (hi - lo) * (rng.random((n_particles, lo.size)) - 0.5) * 0.2
    cost = objective(x)
    pbest, pcost = x.copy(), cost.copy()
    g = int(np.argmin(pcost))
    history = [float(pcost[g])]
    positions = [pbest[g].copy()]
    for k in range(n_iterations):
        w = 0.8 - (0.8 - 0.4) * k / max(n_iterations - 1, 1)
        r1 = rng.random(x.shape)
        r2 = rng.random(x.shape)
        v = w * v + 2.0 * r1 * (pbest - x) + 2.0 * r2 * (pbest[g] - x)
        vmax = hi - lo
        v = np.clip(v, -vmax, vmax)
        x = x + v
        clipped = (x < lo) | (x > hi)
        x = np.clip(x, lo, hi)
        v = np.where(clipped, 0.0, v)
        cost = objective(x)
        better = cost < pcost
        pbest[better] = x[better]
        pcost[better] = cost[better]
        g = int(np.argmin(pcost))
        history.append(float(pcost[g]))
        positions.append(pbest[g].copy())
    return pbest[g].copy(), float(pcost[g]), np.array(history), np.array(positions)


def _link_response(traj, params: JointParams, t) -> tuple[np.ndarray, np.ndarray]:
    """Link angle η(t) and residual ``η − ϑ̃`` for a motor plan ϑ̃ (eq. 17), solve_ivp.

    The motor follows eq. 18 exactly (ϑ = ϑ̃ + (Mgl/K) sin η), so the link obeys
    ``η̈ = ω²(ϑ̃ − η)``; link at rest at ϑ̃(0). Independent of the closed form.
    """
    from scipy.integrate import solve_ivp

    w2 = params.omega**2

    def rhs(tt, y):
        return [y[1], w2 * (float(traj(tt)) - y[0])]

    sol = solve_ivp(rhs, (float(t[0]), float(t[-1])), [traj.start, 0.0], t_eval=t,
                    method="DOP853", rtol=1e-10, atol=1e-12, max_step=traj.t_f / 50)
    eta = sol.y[0]
    return eta, eta - traj(t)


# --------------------------------------------------------------------------- tracking
def _simulate_batch(cfg: ReproductionConfig, params: JointParams, refs, controller: str,
                    T_s) -> dict[str, np.ndarray]:
    """Plant (eq. 2, RK4) under a sampled controller (zero-order hold, period ``dt_s``).

    The control law is evaluated once per step and held, as in a fixed-step Simulink
    model with a discrete controller: evaluating the non-Lipschitz laws (fractional
    powers of e1, e2, s) inside the RK4 stages creates spurious fixed points of the
    RK4 map (stationary states with ė ≠ 0), which sampling avoids. The finite-time
    integral state is advanced with the same held value (forward Euler).

    ``refs``: list of Trajectory; ``T_s``: array of the fixed-time parameter per run
    (ignored for ``controller == "finite"``). Plant starts at rest at η = ϑ = 0, so the
    initial tracking error is e1(0) = ϑ̃(0) = η0. Returns arrays of shape (n, n_t).
    """
    dt = cfg.dt_s
    n_t = int(round(cfg.t_end_s / dt)) + 1
    t = np.arange(n_t) * dt
    R = np.stack([r.evaluate(t, order=2) for r in refs])  # (n, 3, n_t)
    n = len(refs)
    T_s = np.broadcast_to(np.asarray(T_s, dtype=float), (n,))
    K, J_m = params.K, params.J_m
    al, xi, al_s = cfg.alpha, cfg.xi, cfg.alpha_s
    c_slide = math.pi / (2.0 * (T_s - cfg.T_e_s) * al)  # = −π/(2(T_e−T_s)α) > 0
    k_reach = math.pi / (2.0 * T_s * al_s)

    def control(x, r):
        eta, theta, theta_d, z = x[:, 0], x[:, 2], x[:, 3], x[:, 4]
        e1 = r[:, 0] - theta
        e2 = r[:, 1] - theta_d
        phi = K / J_m * (theta - eta) + r[:, 2]
        if controller == "fixed":
            g = fe1(e1, al, xi) + sig(e1, 1.0 + al)
            gd = fe1_derivative(e1, e2, al, xi) + (1.0 + al) * np.abs(e1) ** al * e2
            s = e2 + c_slide * g
            u = -phi - c_slide * gd - k_reach * (sig(s, 1.0 + al_s) + sig(s, 1.0 - al_s))
            zdot = np.zeros_like(e1)
        else:
            w = cfg.q1 * sig(e1, cfg.alpha1) + cfg.q2 * sig(e2, cfg.alpha2)
            s = e2 + z
            u = -phi - w - cfg.kappa1 * smooth_sign(s, cfg.sign_omega) - cfg.kappa2 * s
            zdot = w
        return u, s, e1, e2, zdot

    def f(x, tau):
        return dynamics(0.0, x, tau, params)

    X = np.zeros((n, 5))
    out = {k: np.empty((n, n_t)) for k in ("eta", "theta", "u", "s", "e1", "e2")}
    for i in range(n_t):
        r0 = R[:, :, i]
        u, s, e1, e2, zdot = control(X, r0)
        out["eta"][:, i], out["theta"][:, i] = X[:, 0], X[:, 2]
        out["u"][:, i], out["s"][:, i], out["e1"][:, i], out["e2"][:, i] = u, s, e1, e2
        if i == n_t - 1:
            break
        # sampled controller (zero-order hold over the step), RK4 for the smooth plant
        tau = -J_m * u
        xp = X[:, :4]
        k1 = f(xp, tau)
        k2 = f(xp + 0.5 * dt * k1, tau)
        k3 = f(xp + 0.5 * dt * k2, tau)
        k4 = f(xp + dt * k3, tau)
        X = np.concatenate([xp + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4),
                            (X[:, 4] + dt * zdot)[:, None]], axis=1)
        if not np.all(np.isfinite(X)):
            from ..errors import SimulationDivergedError

            raise SimulationDivergedError(
                f"{controller}-time NTSMC simulation diverged at t = {t[i + 1]:.4f} s",
                time=float(t[i + 1]), quantity="state")
    out["t"] = t
    out["reference"] = R[:, 0, :]
    out["E"] = out["eta"] - out["theta"]
    out["tau"] = -J_m * out["u"]
    return out


def _fixed_time_bound(cfg: ReproductionConfig, T_s: float) -> float:
    """Derived upper bound [s] on the time for |e1| to stay below ``tol_e1_rad``.

    Phase 1 (reaching, eq. 54 / Lemma 6 with μ = α_s): s = 0 for t ≥ T_s, any s(0).
    Phase 2 (sliding, |e1| > ξ): ė1 = −c(sig^(1−α) + sig^(1+α)), c = π/(2(T_s−T_e)α),
    which is Lemma 6 with T = T_s − T_e: |e1| ≤ ξ after at most T_s − T_e more.
    Phase 3 (|e1| ≤ ξ): ė1 = −c·g(e1) with g(e)/e ≥ λ_min > 0, so
    |e1| ≤ ξ·exp(−c λ_min (t − t₂)). Total: T_s + (T_s − T_e) + ln(ξ/tol)/(c λ_min).
    Independent of e1(0) (during reaching |e1| never exceeds |e1(0)| when e2(0) = 0).
    """
    al, xi = cfg.alpha, cfg.xi
    e = np.linspace(1e-9, xi, 20001)
    lam = float(np.min((fe1(e, al, xi) + e ** (1.0 + al)) / e))
    c = math.pi / (2.0 * (T_s - cfg.T_e_s) * al)
    return T_s + (T_s - cfg.T_e_s) + math.log(xi / cfg.tol_e1_rad) / (c * lam)


# --------------------------------------------------------------------------- main
def run_reproduction(config: ReproductionConfig | None = None, *,
                     params: JointParams | None = None,
                     progress: Callable[[str, float], None] | None = None) -> ReproductionData:
    """Compute every figure's data, the summary numbers and the claims table.

    Parameters
    ----------
    config : ReproductionConfig, optional
        Run settings (default: full run, seed 2024, no link length).
    params : JointParams, optional
        Plant parameters (default: :meth:`JointParams.paper`, section 4.1).
    progress : callable(stage: str, fraction: float), optional
        Called as each stage starts (fraction of the work done, 0..1). Numerics never
        print: the CLI turns this into a progress line on a terminal.

    Returns
    -------
    ReproductionData
    """
    cfg = config or ReproductionConfig()
    if not isinstance(cfg, ReproductionConfig):
        from ..errors import InvalidTypeError

        raise InvalidTypeError(f"config must be a ReproductionConfig, got {type(cfg).__name__}")
    p = params or JointParams.paper()
    note = progress or (lambda stage, frac: None)
    timings: dict[str, float] = {}
    sources: dict[str, str] = {}
    figs: dict[str, FigureData] = {}
    summ: dict[str, Any] = {}
    w = p.omega

    # ---------------------------------------------------------------- Figs. 3-4
    t0 = time.perf_counter()
    note("Figs. 3-4: nonlinear function f_e1", 0.0)
    e1 = np.linspace(-1.0, 1.0, 801)
    al, xi = cfg.alpha, cfg.xi
    figs["fig03_fe1"] = FigureData(
        "fig03_fe1", "Nonlinear function f_e1 (eq. 50)", "Figure 3",
        {"": {"e1_rad": e1, "fe1_corrected": fe1(e1, al, xi),
              "fe1_literal_eq50": fe1_literal(e1, al, xi)}},
        {"alpha": al, "xi": xi})
    figs["fig04_fe1_derivative"] = FigureData(
        "fig04_fe1_derivative", "Derivative of f_e1 with respect to e1 (eq. 51)", "Figure 4",
        {"": {"e1_rad": e1, "dfe1_de1": fe1_derivative(e1, 1.0, al, xi)}},
        {"alpha": al, "xi": xi})
    jump_literal = float(abs(fe1_literal(xi * (1 + 1e-12), al, xi)
                             - fe1_literal(xi, al, xi)))
    jump_corr = float(abs(fe1(xi * (1 + 1e-12), al, xi) - fe1(xi, al, xi)))
    summ["fe1"] = {"alpha": al, "xi": xi, "jump_at_xi_literal": jump_literal,
                   "jump_at_xi_corrected": jump_corr,
                   "derivative_at_0_per_rad": float(fe1_derivative(0.0, 1.0, al, xi))}
    sources["fig03_fe1"] = sources["fig04_fe1_derivative"] = "flexjoint.experiments.reproduction"
    timings["figs_3_4"] = time.perf_counter() - t0

    # ---------------------------------------------------------------- Figs. 5-7
    t0 = time.perf_counter()
    note("Figs. 5-7: HOTP cases 1-3", 0.05)
    eps_ideal = 1.0  # eq. 56
    n_pts = 301 if cfg.quick else 601

    def plan_table(trajs, labels, t):
        cols = {"t_s": t}
        for tr, lab in zip(trajs, labels, strict=True):
            y = tr.evaluate(t, order=2)
            cols[f"angle_deg_{lab}"] = np.degrees(y[0])
            cols[f"velocity_deg_s_{lab}"] = np.degrees(y[1])
            cols[f"acceleration_deg_s2_{lab}"] = np.degrees(y[2])
        return cols

    tfs = (3.0, 3.5, 4.0, 4.5, 5.0)
    t5 = np.linspace(0.0, 5.5, n_pts)
    figs["fig05_hotp_case1"] = FigureData(
        "fig05_hotp_case1", "Case 1: HOTP for planning times t_f = 3-5 s (η0 = 10°, ηf = 45°)",
        "Figure 5",
        {"": plan_table([HOTP(eps_ideal, tf, math.radians(10), math.radians(45)) for tf in tfs],
                        [f"tf{tf:g}s" for tf in tfs], t5)},
        {"eps6": eps_ideal, "t_f_s": list(tfs)})
    eta0s = (0.0, 2.5, 5.0, 7.5, 10.0)
    t6 = np.linspace(0.0, 3.5, n_pts)
    figs["fig06_hotp_case2"] = FigureData(
        "fig06_hotp_case2", "Case 2: HOTP for initial angles η0 = 0-10° (ηf = 45°, t_f = 3 s)",
        "Figure 6",
        {"": plan_table([HOTP(eps_ideal, 3.0, math.radians(a), math.radians(45)) for a in eta0s],
                        [f"eta0_{a:g}deg" for a in eta0s], t6)},
        {"eps6": eps_ideal, "eta0_deg": list(eta0s)})
    h3 = HOTP(eps_ideal, 3.0, 0.0, math.radians(10))
    c3 = Cubic(3.0, 0.0, math.radians(10))
    t7 = np.linspace(0.0, 3.5, n_pts)
    figs["fig07_hotp_vs_cubic"] = FigureData(
        "fig07_hotp_vs_cubic", "Case 3: HOTP vs cubic spline (η0 = 0°, ηf = 10°, t_f = 3 s)",
        "Figure 7", {"": plan_table([h3, c3], ["hotp", "cubic"], t7)}, {"eps6": eps_ideal})
    # acceleration jumps at the ends (the continuity claim of section 4.1)
    acc = {name: tr.evaluate(np.array([0.0, 3.0]), order=2)[2]
           for name, tr in (("hotp", h3), ("cubic", c3))}
    summ["case3"] = {
        "hotp_acceleration_jump_at_start_rad_s2": float(abs(acc["hotp"][0])),
        "hotp_acceleration_jump_at_end_rad_s2": float(abs(acc["hotp"][1])),
        "cubic_acceleration_jump_at_start_rad_s2": float(abs(acc["cubic"][0])),
        "cubic_acceleration_jump_at_end_rad_s2": float(abs(acc["cubic"][1])),
    }
    # monotonicity of the HOTP for ε6: p'(τ) = 3τ²(1−τ)²(10 + ε6(2τ − 1))
    tau = np.linspace(0.0, 1.0, 2001)
    eps_grid = np.linspace(-12.0, 12.0, 2401)
    mono = []
    for e6 in eps_grid:
        dp = HOTP(float(e6), 1.0).evaluate(tau, order=1)[1]
        mono.append(bool(np.all(dp >= -1e-12)))
    mono = np.array(mono)
    summ["monotone_eps6_range"] = {"min": float(eps_grid[mono].min()),
                                   "max": float(eps_grid[mono].max())}
    for k in ("fig05_hotp_case1", "fig06_hotp_case2", "fig07_hotp_vs_cubic"):
        sources[k] = "flexjoint.trajectories (HOTP, Cubic)"
    timings["figs_5_7"] = time.perf_counter() - t0

    # ---------------------------------------------------------------- Fig. 8
    t0 = time.perf_counter()
    note("Fig. 8: PSO and residual vibration", 0.1)
    rng = np.random.default_rng(cfg.seed)
    bounds = ((0.0, 1.0), (0.05, 5.0))  # ε6, t_f [s] (section 4.1: 0 ≤ ε6 ≤ 1, 0 < t_f < 5)

    def objective(xs):
        return hotp_residual(xs[:, 0], xs[:, 1], w)

    best, best_cost, hist, gpos = _pso(objective, bounds, n_particles=cfg.pso_particles,
                                 n_iterations=cfg.pso_iterations, rng=rng)
    sources["pso"] = "flexjoint.experiments.reproduction._pso (closed-form objective)"
    eps_opt, tf_opt = float(best[0]), float(best[1])
    # iterations after which the global best stays within (0.01, 0.01 s) of its final value
    far = np.nonzero((np.abs(gpos[:, 0] - gpos[-1, 0]) > 0.01)
                     | (np.abs(gpos[:, 1] - gpos[-1, 1]) > 0.01))[0]
    it_conv = int(far[-1] + 1) if far.size else 0
    move = (math.radians(5.0), math.radians(cfg.eta_f_deg))  # the move of section 4.2
    dmove = move[1] - move[0]
    t_res = np.linspace(0.0, 8.0, 801 if cfg.quick else 1601)
    tab2 = {"t_s": t_res}
    t2_rows = []
    for tf, e6 in TABLE2:
        _, res = _link_response(HOTP(e6, tf, *move), p, t_res)
        tab2[f"residual_deg_tf{tf:g}_eps{e6:g}"] = np.degrees(res)
        closed = float(hotp_residual(e6, tf, w)) * dmove
        sim = _amplitude(res[t_res > tf])
        t2_rows.append({"t_f_s": tf, "eps6": e6, "amplitude_closed_form_rad": closed,
                        "amplitude_simulated_rad": sim})
    hotp_opt = HOTP(eps_opt, tf_opt, *move)
    _, res_opt = _link_response(hotp_opt, p, t_res)
    tab2[f"residual_deg_pso_tf{tf_opt:.4f}_eps{eps_opt:.3g}"] = np.degrees(res_opt)
    _, res_hp = _link_response(HOTP(PAPER_OPT_EPS6, PAPER_OPT_TF_S, *move), p, t_res)
    _, res_cu = _link_response(Cubic(PAPER_OPT_TF_S, *move), p, t_res)
    tabc = {"t_s": t_res, "residual_deg_hotp_paper_optimum": np.degrees(res_hp),
            "residual_deg_cubic": np.degrees(res_cu)}
    figs["fig08_pso_residual"] = FigureData(
        "fig08_pso_residual", "PSO optimisation and residual vibration (η0 = 5°, ηf = 45°)",
        "Figure 8",
        {"pso": {"iteration": np.arange(hist.size, dtype=float),
                 "best_normalised_amplitude": hist, "best_eps6": gpos[:, 0],
                 "best_t_f_s": gpos[:, 1]},
         "table2": tab2, "hotp_vs_cubic": tabc},
        {"eps6_opt": eps_opt, "t_f_opt_s": tf_opt})
    a_paper = float(hotp_residual(PAPER_OPT_EPS6, PAPER_OPT_TF_S, w))
    a_cubic = float(cubic_residual(PAPER_OPT_TF_S, w))
    # the nearest zero of A along ε6 = paper value (the true local optimum near the paper's)
    tf_scan = np.linspace(2.5, 3.5, 20001)
    tf_local = float(tf_scan[np.argmin(hotp_residual(PAPER_OPT_EPS6, tf_scan, w))])
    summ["pso"] = {
        "seed": cfg.seed, "n_particles": cfg.pso_particles, "n_iterations": cfg.pso_iterations,
        "eps6_opt": eps_opt, "t_f_opt_s": tf_opt, "normalised_amplitude_opt": best_cost,
        "amplitude_opt_rad": best_cost * dmove,
        "iterations_to_converge": it_conv,
        "normalised_amplitude_at_paper_optimum": a_paper,
        "amplitude_at_paper_optimum_rad": a_paper * dmove,
        "normalised_amplitude_at_eq58_eps6": float(hotp_residual(PAPER_EQ58_EPS6,
                                                                 PAPER_OPT_TF_S, w)),
        "t_f_local_optimum_at_paper_eps6_s": tf_local,
        "normalised_amplitude_at_local_optimum": float(hotp_residual(PAPER_OPT_EPS6,
                                                                     tf_local, w)),
        "move_rad": dmove,
    }
    summ["table2"] = t2_rows
    summ["hotp_vs_cubic"] = {
        "t_f_s": PAPER_OPT_TF_S, "hotp_amplitude_rad": a_paper * dmove,
        "cubic_amplitude_rad": a_cubic * dmove, "ratio_cubic_over_hotp": a_cubic / a_paper,
        "hotp_amplitude_simulated_rad": _amplitude(res_hp[t_res > PAPER_OPT_TF_S]),
        "cubic_amplitude_simulated_rad": _amplitude(res_cu[t_res > PAPER_OPT_TF_S]),
    }
    sources["fig08_pso_residual"] = ("closed form flexjoint.vibration.hotp_residual; "
                                     "time series scipy solve_ivp of eq. 17")
    timings["fig_8"] = time.perf_counter() - t0

    # ---------------------------------------------------------------- Figs. 9-12
    t0 = time.perf_counter()
    note("Figs. 9-12: fixed-time vs finite-time NTSMC", 0.2)
    keys = list(SCENARIOS)
    refs = [HOTP(PAPER_EQ58_EPS6, PAPER_OPT_TF_S, math.radians(SCENARIOS[k][0]),
                 math.radians(cfg.eta_f_deg)) for k in keys]
    ts_arr = np.array([SCENARIOS[k][1] for k in keys])
    fx = _simulate_batch(cfg, p, refs, "fixed", ts_arr)
    note("Figs. 9-12: finite-time runs", 0.4)
    fn = _simulate_batch(cfg, p, refs, "finite", ts_arr)
    sources["tracking"] = "flexjoint.experiments.reproduction._simulate_batch (RK4)"
    t = fx["t"]
    summ["tracking"] = {}
    for i, k in enumerate(keys):
        eta0, T_s = SCENARIOS[k]
        cols = {"t_s": t, "reference_deg": np.degrees(fx["reference"][i])}
        for lab, r in (("fixed", fx), ("finite", fn)):
            cols[f"theta_deg_{lab}"] = np.degrees(r["theta"][i])
            cols[f"E_deg_{lab}"] = np.degrees(r["E"][i])
            cols[f"e1_deg_{lab}"] = np.degrees(r["e1"][i])
            cols[f"e2_deg_s_{lab}"] = np.degrees(r["e2"][i])
            cols[f"u_rad_s2_{lab}"] = r["u"][i]
            cols[f"tau_Nm_{lab}"] = r["tau"][i]
            cols[f"s_rad_s_{lab}"] = r["s"][i]
        figs[k] = FigureData(
            k, f"Tracking: η0 = {eta0:g}°, ηf = {cfg.eta_f_deg:g}°, T_s = {T_s:g} s",
            f"Figure {9 + i}", {"": cols}, {"eta0_deg": eta0, "T_s_s": T_s})
        after = t >= PAPER_OPT_TF_S
        row: dict[str, Any] = {"eta0_deg": eta0, "T_s_s": T_s}
        for lab, r in (("fixed", fx), ("finite", fn)):
            row[lab] = {
                "e1_settling_time_s": settling_time(t, r["e1"][i], cfg.tol_e1_rad),
                "e2_settling_time_s": settling_time(t, r["e2"][i], 10 * cfg.tol_e1_rad),
                "s_settling_time_s": settling_time(t, r["s"][i], cfg.tol_s),
                "e1_within_xi_time_s": settling_time(t, r["e1"][i], cfg.xi),
                "peak_abs_u_rad_s2": float(np.max(np.abs(r["u"][i]))),
                "peak_abs_tau_Nm": float(np.max(np.abs(r["tau"][i]))),
                "peak_abs_tau_first_0p1s_Nm": float(np.max(np.abs(r["tau"][i][t <= 0.1]))),
                "residual_amplitude_E_after_tf_rad": _amplitude(r["E"][i][after]),
                "max_abs_e1_after_1s_rad": float(np.max(np.abs(r["e1"][i][t >= 1.0]))),
            }
        summ["tracking"][k] = row
    for k in keys:
        sources[k] = sources["tracking"]
    timings["figs_9_12"] = time.perf_counter() - t0

    # ---------------------------------------------------------------- fixed-time property
    t0 = time.perf_counter()
    note("Fixed-time property: e1(0) sweep", 0.6)
    eta0_sweep = np.linspace(1.0, 60.0, cfg.n_sweep)
    refs_s = [HOTP(PAPER_EQ58_EPS6, PAPER_OPT_TF_S, math.radians(a),
                   math.radians(cfg.eta_f_deg)) for a in eta0_sweep]
    T_s_sweep = 1.0
    sw_fx = _simulate_batch(cfg, p, refs_s, "fixed", T_s_sweep)
    note("Fixed-time property: finite-time sweep", 0.8)
    sw_fn = _simulate_batch(cfg, p, refs_s, "finite", T_s_sweep)
    tt = sw_fx["t"]
    conv_fx = settling_time(tt, sw_fx["e1"], cfg.tol_e1_rad)
    conv_fn = settling_time(tt, sw_fn["e1"], cfg.tol_e1_rad)
    bound = _fixed_time_bound(cfg, T_s_sweep)
    nan = float("nan")
    figs["fixed_time_property"] = FigureData(
        "fixed_time_property",
        f"Convergence time of |e1| ≤ {cfg.tol_e1_rad:g} rad vs initial error (T_s = 1 s)",
        "new (Theorem 7, Lemma 6)",
        {"": {"e1_0_deg": eta0_sweep,
              "t_conv_fixed_s": np.array([nan if v is None else v for v in conv_fx]),
              "t_conv_finite_s": np.array([nan if v is None else v for v in conv_fn]),
              "bound_fixed_s": np.full(eta0_sweep.shape, bound)}},
        {"T_s_s": T_s_sweep, "tol_e1_rad": cfg.tol_e1_rad, "horizon_s": cfg.t_end_s})

    def _spread(v):
        vals = [x for x in v if x is not None]
        return (max(vals) - min(vals)) if vals else None

    summ["fixed_time_property"] = {
        "T_s_s": T_s_sweep, "tol_e1_rad": cfg.tol_e1_rad, "bound_s": bound,
        "e1_0_deg": eta0_sweep.tolist(), "t_conv_fixed_s": conv_fx, "t_conv_finite_s": conv_fn,
        "max_t_conv_fixed_s": max([v for v in conv_fx if v is not None], default=None),
        "spread_fixed_s": _spread(conv_fx), "spread_finite_s": _spread(conv_fn),
        "n_not_converged_finite": sum(v is None for v in conv_fn),
        "n_not_converged_fixed": sum(v is None for v in conv_fx),
        "fixed_within_bound": all(v is not None and v <= bound for v in conv_fx),
    }
    sources["fixed_time_property"] = sources["tracking"]
    timings["fixed_time_sweep"] = time.perf_counter() - t0

    note("claims table", 0.98)
    claims = _claims(cfg, summ)
    timings["total"] = float(sum(timings.values()))
    return ReproductionData(cfg, p, figs, summ, claims, sources, timings)


# --------------------------------------------------------------------------- claims
def _fmt_s(v) -> str:
    return "not within the horizon" if v is None else f"{v:.3f} s"


def _mm(cfg: ReproductionConfig, rad: float) -> str:
    if cfg.link_length_m is None:
        return f"{rad:.3g} rad ({rad * 1000:.3g} mm per metre of link length)"
    return (f"{rad:.3g} rad = {rad * cfg.link_length_m * 1000:.3g} mm at L = "
            f"{cfg.link_length_m:g} m")


def _mm_verdict(cfg: ReproductionConfig, rad: float, paper_mm: float, *, rtol: float = 0.5):
    if cfg.link_length_m is None:
        need = paper_mm / 1000 / rad if rad > 0 else float("inf")
        return ("cannot be checked",
                "The paper gives millimetres but no link length L; flexjoint measures the "
                f"link angle. The paper's value would need L = {need:.3g} m. Re-run with "
                "--link-length M to convert.")
    mm = rad * cfg.link_length_m * 1000
    ok = abs(mm - paper_mm) <= rtol * paper_mm
    return ("reproduced" if ok else "differs",
            f"{mm:.3g} mm vs {paper_mm:g} mm at the given L = {cfg.link_length_m:g} m "
            f"({(mm - paper_mm) / paper_mm:+.0%}).")


def _claims(cfg: ReproductionConfig, s: dict[str, Any]) -> list[Claim]:
    c: list[Claim] = []
    pso, hc, tr, ft = s["pso"], s["hotp_vs_cubic"], s["tracking"], s["fixed_time_property"]
    f9, f10 = tr["fig09_track_eta5_ts1"], tr["fig10_track_eta5_ts2"]
    f11, f12 = tr["fig11_track_eta15_ts1"], tr["fig12_track_eta15_ts2"]

    v, d = _mm_verdict(cfg, pso["amplitude_opt_rad"], 0.002)
    c.append(Claim("A1", "Abstract", "HOTP + PSO suppress the vibration amplitude to around "
                   "0.002 mm", "0.002 mm", _mm(cfg, pso["amplitude_opt_rad"]) +
                   f" at the PSO optimum (ε6 = {pso['eps6_opt']:.4g}, t_f = "
                   f"{pso['t_f_opt_s']:.4f} s)", v,
                   d + " Note: section 4.1 says 0.02 mm for the same result (factor 10)."))
    t11 = f11["fixed"]["e1_settling_time_s"]
    c.append(Claim("A2", "Abstract", "With a large initial value the FJM tracks the optimal "
                   "trajectory within 0 to 1 s", "≤ 1 s",
                   f"e1 within {cfg.tol_e1_rad:g} rad after {_fmt_s(t11)} (η0 = 15°, T_s = 1 s)",
                   "reproduced" if t11 is not None and t11 <= 1.0 else "differs",
                   "Convergence time = last exit of |e1| from the tolerance band."))
    sp_fx, sp_fn = ft["spread_fixed_s"], ft["spread_finite_s"]
    ok = sp_fx is not None and (sp_fn is None or ft["n_not_converged_finite"] > 0
                                or sp_fx < sp_fn)
    c.append(Claim("A3", "Abstract / §4.2", "The convergence of the fixed-time NTSMC does not "
                   "depend on the initial value (finite-time NTSMC does)", "qualitative",
                   f"over e1(0) = 1-60°: fixed-time convergence times spread "
                   f"{_fmt_s(sp_fx)}, max {_fmt_s(ft['max_t_conv_fixed_s'])} (derived bound "
                   f"{ft['bound_s']:.3f} s); finite-time spread {_fmt_s(sp_fn)}, "
                   f"{ft['n_not_converged_finite']} of {len(ft['e1_0_deg'])} not converged "
                   f"within {cfg.t_end_s:g} s",
                   "reproduced" if ok and ft["fixed_within_bound"] else "differs",
                   "Fixed time means bounded by a constant, not constant: the fixed-time "
                   "times still vary with e1(0) but stay below the bound."))
    c3 = s["case3"]
    ok = (c3["hotp_acceleration_jump_at_start_rad_s2"] < 1e-9
          and c3["cubic_acceleration_jump_at_start_rad_s2"] > 1e-3)
    c.append(Claim("S1", "§4.1 Fig. 7", "The HOTP acceleration is continuous; the cubic "
                   "spline's acceleration jumps", "qualitative",
                   f"acceleration step at t = 0: HOTP "
                   f"{c3['hotp_acceleration_jump_at_start_rad_s2']:.2g} rad/s², cubic "
                   f"{c3['cubic_acceleration_jump_at_start_rad_s2']:.3g} rad/s² (= 6Δ/t_f²)",
                   "reproduced" if ok else "differs"))
    mr = s["monotone_eps6_range"]
    c.append(Claim("S2", "§4.1", "0 ≤ ε6 ≤ 1 keeps the motor trajectory monotonically "
                   "increasing", "0 ≤ ε6 ≤ 1",
                   f"monotone exactly for {mr['min']:.3g} ≤ ε6 ≤ {mr['max']:.3g} "
                   "(p′(τ) = 3τ²(1−τ)²(10 + ε6(2τ−1)))",
                   "reproduced" if mr["min"] <= 0 and mr["max"] >= 1 else "differs",
                   "The paper's interval is sufficient; the exact condition is |ε6| ≤ 10."))
    ok = (abs(pso["t_f_opt_s"] - PAPER_OPT_TF_S) < 0.01
          and abs(pso["eps6_opt"] - PAPER_OPT_EPS6) < 1e-3)
    c.append(Claim("S3", "§4.1 Fig. 8(a)", "PSO finds the optimum t_f = 2.928 s, "
                   "ε6 = 0.0039761", "t_f = 2.928 s, ε6 = 0.0039761",
                   f"t_f = {pso['t_f_opt_s']:.4f} s, ε6 = {pso['eps6_opt']:.4g}, normalised "
                   f"A = {pso['normalised_amplitude_opt']:.2g} (seed {pso['seed']}); at the "
                   f"paper's point A = {pso['normalised_amplitude_at_paper_optimum']:.3g}",
                   "reproduced" if ok else "differs",
                   "The residual A(ε6, t_f) vanishes on whole curves of the (ε6, t_f) plane, "
                   "so the optimum is not unique; the paper's point is not a zero: for its ε6 "
                   f"the nearest zero is at t_f = {pso['t_f_local_optimum_at_paper_eps6_s']:.4f}"
                   f" s (A = {pso['normalised_amplitude_at_local_optimum']:.2g}). The paper's "
                   "eq. 58 uses yet another ε6 = 4.2146e-3."))
    c.append(Claim("S4", "§4.1 Fig. 8(a)", "PSO converges in 3 iterations", "3 iterations",
                   f"{pso['iterations_to_converge']} iterations until the global best stays "
                   f"within 0.01 (ε6) and 0.01 s (t_f) of its final value "
                   f"({pso['n_particles']} particles, seed {pso['seed']})",
                   "reproduced" if pso["iterations_to_converge"] <= 3 else "differs",
                   "Depends on the seed and on the stopping tolerance, which the paper does "
                   "not give."))
    t2 = s["table2"]
    amps = [r["amplitude_closed_form_rad"] for r in t2]
    best_idx = int(np.argmin(amps))
    c.append(Claim("S5", "§4.1 Fig. 8(b)", "Among the Table 2 parameters, (t_f, ε6) = "
                   "(2.928, 0.0039761) gives the smallest residual vibration",
                   "(2.928, 0.0039761) best",
                   "amplitudes " + ", ".join(f"({r['t_f_s']:g}, {r['eps6']:g}): "
                                             f"{r['amplitude_closed_form_rad']:.3g} rad"
                                             for r in t2),
                   "reproduced" if best_idx == 2 else "differs",
                   "Closed form (corrected eq. 45); the time-domain simulation agrees "
                   "(summary.json table2)."))
    ratio = hc["ratio_cubic_over_hotp"]
    c.append(Claim("S6", "§4.1 Fig. 8(c)", "Residual vibration: cubic spline about 1.8 mm, "
                   "HOTP only 0.02 mm", "1.8 mm vs 0.02 mm (ratio 90)",
                   f"cubic {hc['cubic_amplitude_rad']:.3g} rad vs HOTP "
                   f"{hc['hotp_amplitude_rad']:.3g} rad (ratio {ratio:.3g}) at t_f = 2.928 s",
                   "differs" if abs(ratio - 90) > 0.25 * 90 else "reproduced",
                   f"The ratio does not depend on the link length; flexjoint's is {ratio:.3g}"
                   " vs the paper's 90. " + _mm_verdict(cfg, hc["cubic_amplitude_rad"], 1.8)[1]))
    t9 = f9["fixed"]["e1_settling_time_s"]
    c.append(Claim("T1", "§4.2 Fig. 9(a)", "η0 = 5°, T_s = 1 s: the fixed-time NTSMC tracks "
                   "the optimal trajectory at 0.5 s", "0.5 s",
                   f"{_fmt_s(t9)} (|e1| ≤ {cfg.tol_e1_rad:g} rad)",
                   "reproduced" if t9 is not None and abs(t9 - 0.5) <= 0.2 else "differs",
                   "Tolerance-dependent: the paper does not state one (±0.2 s accepted)."))
    e2t = f9["fixed"]["e2_settling_time_s"]
    ok = t9 is not None and t9 <= 1.0 and e2t is not None and e2t <= 1.0
    c.append(Claim("T2", "§4.2 Fig. 9(c, d)", "η0 = 5°, T_s = 1 s: e1 and e2 converge to 0 "
                   "within 1 s", "≤ 1 s", f"e1 {_fmt_s(t9)}, e2 {_fmt_s(e2t)}",
                   "reproduced" if ok else "differs"))
    st = f9["fixed"]["s_settling_time_s"]
    c.append(Claim("T3", "§4.2 Fig. 9(f)", "The sliding surface converges to 0 within 0.3 s",
                   "≤ 0.3 s", f"|s| ≤ {cfg.tol_s:g} after {_fmt_s(st)} (T_s = 1 s); "
                   f"{_fmt_s(f10['fixed']['s_settling_time_s'])} at T_s = 2 s",
                   "reproduced" if st is not None and st <= 0.3 else "differs",
                   "The reaching law of eq. 54 only guarantees s = 0 by T_s (Lemma 6)."))
    ra = f9["fixed"]["residual_amplitude_E_after_tf_rad"]
    v, d = _mm_verdict(cfg, ra, 0.5)
    c.append(Claim("T4", "§4.2 Fig. 9(b)", "η0 = 5°: residual vibration amplitude 0.5 mm",
                   "0.5 mm", _mm(cfg, ra) + " (half peak-to-peak of E = η − ϑ after t_f)",
                   v, d))
    t10 = f10["fixed"]["e1_settling_time_s"]
    c.append(Claim("T5", "§4.2 Fig. 10(a)", "η0 = 5°, T_s = 2 s: tracks the optimal trajectory "
                   "at 1.2 s", "1.2 s", _fmt_s(t10),
                   "reproduced" if t10 is not None and abs(t10 - 1.2) <= 0.2 else "differs"))
    ok = t10 is not None and t10 <= 2.0
    c.append(Claim("T6", "§4.2 Fig. 10(c, d)", "η0 = 5°, T_s = 2 s: e1, e2 converge within "
                   "2 s", "≤ 2 s", f"e1 {_fmt_s(t10)}, e2 "
                   f"{_fmt_s(f10['fixed']['e2_settling_time_s'])}",
                   "reproduced" if ok else "differs"))
    ok = all(r["fixed"]["e1_settling_time_s"] is not None
             and r["fixed"]["e1_settling_time_s"] <= r["T_s_s"] for r in (f11, f12))
    c.append(Claim("T7", "§4.2 Figs. 11-12", "η0 = 15°: the fixed-time NTSMC still converges "
                   "within the fixed time T_s", "≤ T_s",
                   f"T_s = 1 s: {_fmt_s(f11['fixed']['e1_settling_time_s'])}; T_s = 2 s: "
                   f"{_fmt_s(f12['fixed']['e1_settling_time_s'])}",
                   "reproduced" if ok else "differs"))
    fn11 = f11["finite"]["e1_settling_time_s"]
    c.append(Claim("T8", "§4.2 Figs. 11-12", "η0 = 15°: the finite-time NTSMC converges only "
                   "within 4 s", "≈ 4 s",
                   f"{_fmt_s(fn11)} (η0 = 5°: "
                   f"{_fmt_s(f9['finite']['e1_settling_time_s'])})",
                   "reproduced" if fn11 is not None and abs(fn11 - 4.0) <= 1.0 else "differs",
                   "Finite-time gains of eq. 60, smoothed sign ω = 30, integral state 0 at "
                   "t = 0."))
    ra15 = f11["fixed"]["residual_amplitude_E_after_tf_rad"]
    v, d = _mm_verdict(cfg, ra15, 0.05)
    c.append(Claim("T9", "§4.2", "η0 = 15°: the vibration amplitude decreases to 0.05 mm",
                   "0.05 mm", _mm(cfg, ra15), v,
                   d + f" Ratio to the η0 = 5° case: flexjoint {ra15 / ra:.3g}, paper 0.1."))
    pk = [(r["fixed"]["peak_abs_tau_first_0p1s_Nm"], r["finite"]["peak_abs_tau_first_0p1s_Nm"])
          for r in (f9, f10, f11, f12)]
    ok = all(a < b for a, b in pk)
    c.append(Claim("T10", "§1 contribution (3)", "The fixed-time NTSMC has smaller initial "
                   "control peaks than the finite-time NTSMC", "qualitative",
                   "peak |τ| in the first 0.1 s, fixed vs finite [N·m]: " +
                   "; ".join(f"{a:.3g} vs {b:.3g}" for a, b in pk),
                   "reproduced" if ok else "differs", "Figs. 9-12 order."))
    ok = all(r["fixed"]["e1_within_xi_time_s"] is not None
             and r["fixed"]["e1_within_xi_time_s"] <= r["T_s_s"] for r in (f9, f10, f11, f12))
    c.append(Claim("T11", "§3.3 Theorem 7", "|e1| ≤ ξ for t ≥ T_s", "≤ T_s",
                   "holds in all four scenarios" if ok else "violated in a scenario",
                   "reproduced" if ok else "differs",
                   f"Trivially: with ξ = {cfg.xi:g} rad ({math.degrees(cfg.xi):.1f}°) the "
                   "initial errors 5° and 15° already lie inside the band; ξ = 0.55 also "
                   "violates the paper's own ξ ∈ (0, 1/e)."))
    c.append(Claim("C1", "§5 Conclusion", "The method reduces the vibration between joint and "
                   "motor trajectory and improves the control precision", "qualitative",
                   "covered by S5, S6, T1-T10; no quantitative statement in the conclusion",
                   "cannot be checked", "No number is given."))
    return c
