"""Everything behind ``flexjoint reproduce``: the paper's simulation figures as data.

:func:`run_reproduction` computes, without any I/O, the data of every simulation figure
of Guan et al. (Figs. 3-12), the fixed-time property sweep (convergence time versus
initial error for both controllers, with the derived bound), the scalar results the
report quotes, and the claims table (paper value beside the flexjoint value, with a
verdict). The presentation layer (:mod:`flexjoint.presentation.plotting.paper`,
:mod:`flexjoint.presentation.report`,
``flexjoint.cli.reproduce``) turns the returned :class:`ReproductionData` into files.

It is built on the public library only: :func:`flexjoint.experiments.section41.run_section41`
(Figs. 5-8: trajectories, Table 2, PSO optimum, residual series),
:class:`~flexjoint.FixedTimeNTSMC` / :class:`~flexjoint.FiniteTimeNTSMC` and
:func:`~flexjoint.simulate` (Figs. 9-12 and the sweep), :mod:`flexjoint.analysis.metrics`.
``ReproductionData.sources`` records which function produced each piece.

Simulation choices (recorded in the summary): Figs. 9-12 start the plant at rest at 0 rad,
so the initial tracking error is e1(0) = η0 (the paper's "initial value of the
trajectory"); the fixed-time property sweep keeps the reference (5° → 45°) and varies only
e1(0). The tracking runs use the sampled-control RK4 (``rk4-zoh``: a 2 kHz digital
controller at the default step) and are cross-checked with the RK4 that evaluates the
control law inside its stages; the convergence times agree to a few steps. Both run on the
compiled kernels (``"rk4-zoh-compiled"``, ``"rk4-compiled"``; ``compiled=False`` selects the
numpy backends): same integrator, equal to the numpy backend run by run (tested to 1e-9).
"Converged" means ``|e1| < tol_e1_rad`` from then on (the paper states no tolerance).

Conventions: SI units and radians throughout; degrees appear only in column names
ending in ``_deg``. The only randomness is the PSO, seeded by ``config.seed``.
"""

from __future__ import annotations

import math
import re
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flexjoint.analysis import metrics
from flexjoint.analysis.vibration import cubic_residual, hotp_residual
from flexjoint.control import FiniteTimeNTSMC, FixedTimeNTSMC
from flexjoint.errors import (
    DoubtfulSettingWarning,
    InvalidParameterError,
    InvalidTypeError,
    check_in_range,
    check_int,
    check_positive,
    check_real,
    suggest_keywords,
)
from flexjoint.experiments.section41 import (
    EQ58_EPS6,
    PAPER_OPTIMUM,
    residual_time_series,
    run_section41,
)
from flexjoint.models.params import JointParams
from flexjoint.simulation import available_backends, simulate
from flexjoint.trajectories import HOTP, hotp_monotonic_interval

__all__ = [
    "ReproductionConfig",
    "FigureData",
    "Claim",
    "ReproductionData",
    "run_reproduction",
    "fixed_time_bound",
    "FIGURE_KEYS",
    "SCENARIOS",
]

#: paper values quoted in the claims table (section 4)
PAPER_OPT_EPS6, PAPER_OPT_TF_S = PAPER_OPTIMUM
PAPER_EQ58_EPS6 = EQ58_EPS6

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

#: tracking integrators (flexjoint.simulate backends); the first is the default
_METHODS = ("rk4-zoh", "rk4")
#: compiled kernels running the same integrator (flexjoint._compiled.closed_loop; equal to the numpy
#: backend to rounding on these runs, tested in tests/test_kernels.py)
_COMPILED = {"rk4-zoh": "rk4-zoh-compiled", "rk4": "rk4-compiled"}


def _backend(method: str, compiled: bool) -> str:
    """The :func:`flexjoint.simulate` backend that runs ``method`` (compiled when available)."""
    fast = _COMPILED.get(method)
    if compiled and fast is not None and fast in available_backends():
        return fast
    return method

#: the four tracking scenarios of section 4.2: figure key -> (η0 [deg], T_s [s])
SCENARIOS: dict[str, tuple[float, float]] = {
    "fig09_track_eta5_ts1": (5.0, 1.0),
    "fig10_track_eta5_ts2": (5.0, 2.0),
    "fig11_track_eta15_ts1": (15.0, 1.0),
    "fig12_track_eta15_ts2": (15.0, 2.0),
}


# --------------------------------------------------------------------------- config
@suggest_keywords
@dataclass(frozen=True)
class ReproductionConfig:
    """Settings of one reproduction run (SI units; 0 means "the default for the mode").

    Parameters
    ----------
    quick : bool
        Coarser time step, fewer sweep points and PSO iterations (for tests); the same
        files and panels are produced.
    seed : int
        Seed of the PSO generator (recorded in the report), >= 0.
    link_length_m : float or None
        Link length L [m] used to convert link angles to tip displacements in mm
        (``mm = 1000 · L · rad``, arc length). ``None``: the paper's millimetre figures
        cannot be checked and are reported as such.
    dt_s : float
        Fixed step of the RK4 tracking simulations [s] (default 5e-4; quick 2e-3).
    method : {"rk4-zoh", "rk4"}
        Integrator of the tracking runs (:func:`flexjoint.simulate` backend).
        ``"rk4-zoh"`` (default): the control is sampled every ``dt_s`` and held (a 2 kHz
        digital controller); ``"rk4"``: the control law is evaluated inside the RK4
        stages. Each run is cross-checked with the other one (``integrator_check``).
    t_end_s : float
        Horizon of the tracking simulations [s] (default 6; quick 5).
    n_sweep : int
        Number of initial errors in the fixed-time property sweep (default 16; quick 4).
    sweep_max_deg : float
        Largest initial error of the sweep [deg] (the sweep spans 1° to this).
    pso_particles, pso_iterations : int
        PSO swarm size (paper: 50) and iterations (default 60; quick 15).
    tol_e1_rad, tol_s : float
        Tolerances defining "converged" for e1 [rad] and s [rad/s] (the paper gives none).
    eta_f_deg : float
        Target angle of the tracking runs [deg] (paper: 45).
    alpha, xi, T_e_s, alpha_s : float
        Fixed-time NTSMC gains of section 4.2 (0.6, 0.55, 0.3 s, 0.1).
    """

    quick: bool = False
    seed: int = 2024
    link_length_m: float | None = None
    dt_s: float = 0.0
    method: str = "rk4-zoh"
    t_end_s: float = 0.0
    n_sweep: int = 0
    sweep_max_deg: float = 60.0
    pso_particles: int = 50
    pso_iterations: int = 0
    tol_e1_rad: float = 1e-3
    tol_s: float = 1e-3
    eta_f_deg: float = 45.0
    alpha: float = 0.6
    xi: float = 0.55
    T_e_s: float = 0.3
    alpha_s: float = 0.1
    q1: float = 70.0
    q2: float = 90.0
    alpha1: float = 0.2
    alpha2: float = 0.3
    kappa1: float = 3.0
    kappa2: float = 1.0
    omega_sgn: float = 30.0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if not isinstance(self.quick, (bool, np.bool_)):
            raise InvalidTypeError(f"quick must be True or False, got {self.quick!r}")
        set_(self, "quick", bool(self.quick))
        set_(self, "seed", check_int("seed", self.seed, minimum=0))
        if self.link_length_m is not None:
            set_(self, "link_length_m",
                 check_positive("link_length_m", self.link_length_m, unit="m"))
        q = self.quick
        defaults = {"dt_s": 2e-3 if q else 5e-4, "t_end_s": 5.0 if q else 6.0,
                    "n_sweep": 4 if q else 16, "pso_iterations": 15 if q else 60}
        for name, default in defaults.items():
            if not getattr(self, name):
                set_(self, name, default)
        set_(self, "dt_s", check_in_range("dt_s", self.dt_s, 0.0, 0.01, hi_open=False,
                                          unit="s", hint="use a step of at most 0.01 s"))
        if self.method not in _METHODS:
            raise InvalidParameterError(
                f"method must be one of {', '.join(map(repr, _METHODS))}, got {self.method!r}")
        set_(self, "t_end_s", check_in_range("t_end_s", self.t_end_s, 3.0, 60.0,
                                             lo_open=False, hi_open=False, unit="s"))
        set_(self, "n_sweep", check_int("n_sweep", self.n_sweep, minimum=2))
        set_(self, "sweep_max_deg", check_in_range("sweep_max_deg", self.sweep_max_deg,
                                                   1.0, 90.0, hi_open=False, unit="deg"))
        set_(self, "pso_particles", check_int("pso_particles", self.pso_particles, minimum=2))
        set_(self, "pso_iterations", check_int("pso_iterations", self.pso_iterations,
                                               minimum=1))
        for name in ("tol_e1_rad", "tol_s", "T_e_s", "xi", "q1", "q2", "kappa1", "kappa2",
                     "omega_sgn"):
            set_(self, name, check_positive(name, getattr(self, name)))
        if not self.T_e_s < 1.0:
            raise InvalidParameterError(
                f"T_e_s must be < 1 s (the paper's scenarios use T_s = 1 s and 2 s and "
                f"Assumption 3 needs T_s > T_e), got {self.T_e_s!r} s")
        for name in ("alpha", "alpha_s", "alpha1", "alpha2"):
            set_(self, name, check_in_range(name, getattr(self, name), 0.0, 1.0))
        set_(self, "eta_f_deg", check_real("eta_f_deg", self.eta_f_deg))

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}

    def finite_time(self) -> FiniteTimeNTSMC:
        """The finite-time NTSMC of eqs. 59-60 with these gains."""
        return FiniteTimeNTSMC(q1=self.q1, q2=self.q2, alpha1=self.alpha1, alpha2=self.alpha2,
                               kappa1=self.kappa1, kappa2=self.kappa2, omega=self.omega_sgn)


# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class FigureData:
    """The data behind one figure: named tables of equal-length columns.

    ``tables`` maps a table name to ``{column: 1-D array}``; each table becomes one CSV
    file (``<key>.csv`` for the table named ``""``, ``<key>_<name>.csv`` otherwise).
    Column names carry their unit (``t_s``, ``..._deg``, ``..._rad_s``).
    """

    key: str
    title: str
    paper_ref: str
    tables: dict[str, dict[str, np.ndarray]]
    meta: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Claim:
    """One quantitative statement of the paper beside what flexjoint measures.

    ``verdict`` is ``"reproduced"``, ``"differs"`` or ``"cannot be checked"``; ``detail``
    says by how much and why.
    """

    id: str
    where: str
    claim: str
    paper: str
    flexjoint: str
    verdict: str
    detail: str = ""

    def to_dict(self) -> dict[str, str]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class ReproductionData:
    """Everything :func:`run_reproduction` computed (no I/O performed).

    Attributes
    ----------
    config : ReproductionConfig
    params : JointParams
    figures : dict key -> FigureData, in :data:`FIGURE_KEYS` order
    summary : dict
        Every number the report quotes (JSON-ready; ``None`` = "not reached").
    claims : list of Claim
    sources : dict
        Which library function produced each piece.
    timings_s : dict
        Wall time per stage [s].
    """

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


# --------------------------------------------------------------------------- helpers
def _amplitude(y) -> float:
    """Half peak-to-peak of a signal [same unit]."""
    y = np.asarray(y, dtype=float)
    return 0.5 * float(np.max(y) - np.min(y))


def _fixed_time(cfg: ReproductionConfig, T_s: float, fe1: str = "c1",
                caught: list[str] | None = None) -> FixedTimeNTSMC:
    """The section-4.2 fixed-time controller; its DoubtfulSettingWarning (ξ = 0.55 is
    outside the paper's own (0, 1/e)) is recorded in ``caught`` instead of raised."""
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always", DoubtfulSettingWarning)
        ctrl = FixedTimeNTSMC(alpha=cfg.alpha, xi=cfg.xi, T_e=cfg.T_e_s, T_s=T_s,
                              alpha_s=cfg.alpha_s, fe1=fe1)
    if caught is not None:
        for w in rec:
            msg = str(w.message)
            if msg not in caught:
                caught.append(msg)
    return ctrl


def fixed_time_bound(controller: FixedTimeNTSMC, tol: float) -> dict[str, float]:
    """Upper bounds [s] of the fixed-time NTSMC (eq. 54, d = 0), any initial state.

    Used when the controller has no ``time_bounds`` method; same keys. With
    ``c = π/(2(T_s−T_e)α)`` and ``k_s = π/(2T_sα_s)``:

    1. ``reaching_s``: ``ṡ = −k_s(sig(s)^{1+α_s} + sig(s)^{1−α_s})`` is Lemma 6 with
       μ = α_s, so ``s = 0`` for ``t ≥ T_s`` whatever ``s(0)``.
    2. ``sliding_outside_s``: on s = 0 with ``|e1| > ξ``,
       ``ė1 = −c(sig(e1)^{1−α} + sig(e1)^{1+α})`` is Lemma 6 with ``T = T_s − T_e``:
       ``|e1| ≤ ξ`` at most ``T_s − T_e`` later.
    3. ``inside_s``: on s = 0 with ``|e1| ≤ ξ``, ``ė1 = −c·g(e1)`` with
       ``g = f_e1 + sig^{1+α}`` and ``g(e)/e ≥ λ = min_{0<e≤ξ} g(e)/e > 0``, so
       ``|e1| ≤ ξ·e^{−cλ(t−t₂)}``: at most ``ln(ξ/tol)/(cλ)``.

    ``region_bound_s`` = 1 + 2 (Theorem 7 claims ``T_s``: phase 2 is what that misses),
    ``convergence_bound_s`` = 1 + 2 + 3; both independent of e1(0).
    """
    xi = controller.xi
    e = np.linspace(xi * 1e-9, xi, 20001)
    lam = float(np.min((controller.fe1_value(e) + e ** (1.0 + controller.alpha)) / e))
    if not lam > 0.0:
        raise InvalidParameterError(
            f"f_e1 + sig(e1)^(1+α) is not positive on (0, ξ] for alpha={controller.alpha!r}, "
            f"xi={xi!r} (min ratio {lam!r}); no exponential phase, choose other gains")
    tol = check_positive("tol", tol, unit="rad")
    inside = max(math.log(xi / tol), 0.0) / (controller.c * lam)
    outside = controller.T_s - controller.T_e
    return {"reaching_s": float(controller.T_s), "sliding_outside_s": outside,
            "inside_s": inside, "region_bound_s": controller.T_s + outside,
            "convergence_bound_s": controller.T_s + outside + inside,
            "paper_claim_s": float(controller.T_s), "tol_rad": tol}


def _curves_table(curves) -> dict[str, np.ndarray]:
    """Section-4.1 TrajectoryCurves (same t grid length) -> one table in degrees."""
    n = max(c.t.size for c in curves)
    cols: dict[str, np.ndarray] = {}
    for c in curves:
        lab = re.sub(r"[^0-9A-Za-z.]+", "_", c.label.replace("[10]", "")).strip("_")
        if c.t.size != n:
            raise InvalidParameterError("section-4.1 curves must share their sample count")
        cols[f"t_s_{lab}"] = c.t
        cols[f"angle_deg_{lab}"] = np.degrees(c.position)
        cols[f"velocity_deg_s_{lab}"] = np.degrees(c.velocity)
        cols[f"acceleration_deg_s2_{lab}"] = np.degrees(c.acceleration)
    return cols


# --------------------------------------------------------------------------- main
def run_reproduction(config: ReproductionConfig | None = None, *,
                     params: JointParams | None = None,
                     progress: Callable[[str, float], None] | None = None,
                     compiled: bool = True) -> ReproductionData:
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
    backend = _backend(cfg.method, bool(compiled))
    note = progress or (lambda stage, frac: None)
    timings: dict[str, float] = {}
    sources: dict[str, str] = {}
    figs: dict[str, FigureData] = {}
    summ: dict[str, Any] = {}
    doubtful: list[str] = []
    w = p.omega

    # ---------------------------------------------------------------- Figs. 3-4
    t0 = time.perf_counter()
    note("Figs. 3-4: nonlinear function f_e1", 0.0)
    c1 = _fixed_time(cfg, 1.0, "c1", doubtful)
    lit = _fixed_time(cfg, 1.0, "literal", doubtful)
    xi = cfg.xi
    e1 = np.linspace(-1.0, 1.0, 801)
    figs["fig03_fe1"] = FigureData(
        "fig03_fe1", "Nonlinear function f_e1 (eq. 50)", "Figure 3",
        {"": {"e1_rad": e1, "fe1_corrected": c1.fe1_value(e1),
              "fe1_literal_eq50": lit.fe1_value(e1)}},
        {"alpha": cfg.alpha, "xi": xi})
    figs["fig04_fe1_derivative"] = FigureData(
        "fig04_fe1_derivative", "Derivative df_e1/de1 (eq. 51 divided by e2)", "Figure 4",
        {"": {"e1_rad": e1, "dfe1_de1_corrected": c1.fe1_derivative(e1),
              "dfe1_de1_literal_eq51": lit.fe1_derivative(e1)}},
        {"alpha": cfg.alpha, "xi": xi})
    above = np.nextafter(xi, 2.0)
    summ["fe1"] = {
        "alpha": cfg.alpha, "xi_rad": xi,
        "jump_at_xi_literal": float(abs(lit.fe1_value(above) - lit.fe1_value(xi))),
        "jump_at_xi_corrected": float(abs(c1.fe1_value(above) - c1.fe1_value(xi))),
        "slope_jump_at_xi_corrected": float(abs(c1.fe1_derivative(above)
                                                - c1.fe1_derivative(xi))),
        "slope_at_0_corrected": float(c1.fe1_derivative(0.0)),
        "slope_at_0_literal": float(lit.fe1_derivative(0.0)),
    }
    sources["fig03_fe1"] = sources["fig04_fe1_derivative"] = (
        "flexjoint.FixedTimeNTSMC.fe1_value / fe1_derivative (fe1='c1' and 'literal')")
    timings["figs_3_4"] = time.perf_counter() - t0

    # ---------------------------------------------------------------- Figs. 5-8 (§4.1)
    t0 = time.perf_counter()
    note("Figs. 5-8: HOTP cases, Table 2, PSO", 0.05)
    s41 = run_section41(p, rng=cfg.seed, n_particles=cfg.pso_particles,
                        iterations=cfg.pso_iterations, n_points=201 if cfg.quick else 401,
                        series_duration=8.0, series_points=401 if cfg.quick else 1601)
    src41 = "flexjoint.experiments.section41.run_section41"
    for key, curves, title, ref in (
            ("fig05_hotp_case1", s41.case1,
             "Case 1: HOTP (ε6 = 1) for t_f = 3-5 s, η0 = 10°, ηf = 45°", "Figure 5"),
            ("fig06_hotp_case2", s41.case2,
             "Case 2: HOTP (ε6 = 1) for η0 = 0-10°, ηf = 45°, t_f = 3 s", "Figure 6"),
            ("fig07_hotp_vs_cubic", s41.case3,
             "Case 3: HOTP (ε6 = 1) vs cubic spline, η0 = 0°, ηf = 10°, t_f = 3 s",
             "Figure 7")):
        figs[key] = FigureData(key, title, ref, {"": _curves_table(curves)},
                               {"labels": [c.label for c in curves]})
        sources[key] = src41
    hotp3, cubic3 = s41.case3
    summ["case3"] = {
        "hotp_acceleration_at_start_rad_s2": float(abs(hotp3.acceleration[0])),
        "hotp_acceleration_at_end_rad_s2": float(abs(hotp3.acceleration[-1])),
        "cubic_acceleration_at_start_rad_s2": float(abs(cubic3.acceleration[0])),
        "cubic_acceleration_at_end_rad_s2": float(abs(cubic3.acceleration[-1])),
    }
    lo, hi = hotp_monotonic_interval()
    summ["monotone_eps6_interval"] = {"min": lo, "max": hi}
    # independent check of the interval: sample p'(τ) of the HOTP on a grid
    tau = np.linspace(0.0, 1.0, 401)
    summ["monotone_eps6_sampled"] = {
        str(e6): bool(np.all(HOTP(e6, 1.0).evaluate(tau, order=1)[1] >= -1e-12))
        for e6 in (-10.5, -10.0, 0.0, 1.0, 10.0, 10.5)}

    opt = s41.optimum
    ph = opt.pso.best_position_history
    far = np.nonzero((np.abs(ph[:, 0] - ph[-1, 0]) > 0.01)
                     | (np.abs(ph[:, 1] - ph[-1, 1]) > 0.01))[0]
    it_conv = int(far[-1] + 1) if far.size else 0
    move = s41.table2[0].case3_rad / s41.table2[0].closed_form
    # Fig. 8(c) compares the HOTP and the cubic at the same duration (the paper's 2.928 s)
    series_c = residual_time_series(p, optimum=(opt.eps6, opt.t_f), duration=8.0,
                                    n_points=401 if cfg.quick else 1601,
                                    cubic_t_f=PAPER_OPT_TF_S)
    all_series = list(s41.residual_series) + [sr for sr in series_c if sr.kind == "cubic"]
    series = {sr.label: sr for sr in all_series}
    tab_b = {"t_after_tf_s": s41.residual_series[0].t_after}
    tab_c = {"t_after_tf_s": s41.residual_series[0].t_after}
    for sr in all_series:
        col = "deviation_deg_" + re.sub(r"[^0-9A-Za-z.]+", "_",
                                        sr.label.replace("[10]", "")).strip("_")
        if (sr.kind == "cubic" and abs(sr.t_f - PAPER_OPT_TF_S) < 1e-12) or \
                sr.label.startswith("HOTP"):
            tab_c[col] = np.degrees(sr.deviation)
        if sr.label.startswith("Table 2") or sr.label.startswith("HOTP optimum"):
            tab_b[col] = np.degrees(sr.deviation)
    figs["fig08_pso_residual"] = FigureData(
        "fig08_pso_residual",
        f"PSO and residual link vibration η − ηf after t_f (move 0° → 10°, seed {cfg.seed})",
        "Figure 8",
        {"pso": {"iteration": np.arange(opt.history.size, dtype=float),
                 "best_normalised_amplitude": opt.history, "best_eps6": ph[:, 0],
                 "best_t_f_s": ph[:, 1]},
         "table2": tab_b, "hotp_vs_cubic": tab_c},
        {"eps6_opt": opt.eps6, "t_f_opt_s": opt.t_f})
    sources["fig08_pso_residual"] = src41 + " (optimize_hotp, residual_response)"
    a_paper = s41.paper_optimum_residual
    a_cubic = float(cubic_residual(PAPER_OPT_TF_S, w))
    tf_scan = np.linspace(2.5, 3.5, 20001)
    tf_local = float(tf_scan[np.argmin(hotp_residual(PAPER_OPT_EPS6, tf_scan, w))])
    summ["pso"] = {
        "seed": cfg.seed, "n_particles": cfg.pso_particles, "n_iterations": cfg.pso_iterations,
        "eps6_opt": opt.eps6, "t_f_opt_s": opt.t_f,
        "normalised_amplitude_opt": opt.residual_normalized,
        "amplitude_opt_rad": opt.residual_normalized * move,
        "iterations_to_converge": it_conv,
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
    summ["table2"] = [r.to_dict() for r in s41.table2]
    summ["hotp_vs_cubic"] = {
        "t_f_s": PAPER_OPT_TF_S, "move_rad": move,
        "hotp_amplitude_rad": a_paper * move, "cubic_amplitude_rad": a_cubic * move,
        "ratio_cubic_over_hotp": a_cubic / a_paper,
        "series_amplitudes_rad": {k: v.amplitude_rad for k, v in series.items()},
    }
    timings["figs_5_8"] = time.perf_counter() - t0

    # ---------------------------------------------------------------- Figs. 9-12 (§4.2)
    t0 = time.perf_counter()
    note("Figs. 9-12: fixed-time vs finite-time NTSMC", 0.15)
    keys = list(SCENARIOS)
    etaf = math.radians(cfg.eta_f_deg)
    refs = [HOTP(PAPER_EQ58_EPS6, PAPER_OPT_TF_S, math.radians(SCENARIOS[k][0]), etaf)
            for k in keys]
    span = (0.0, cfg.t_end_s)
    fixed_ctrls = [_fixed_time(cfg, SCENARIOS[k][1], "c1", doubtful) for k in keys]
    fx = simulate(p, fixed_ctrls, refs, t_span=span, dt=cfg.dt_s, method=backend)
    note("Figs. 9-12: finite-time runs", 0.35)
    fn = simulate(p, cfg.finite_time(), refs, t_span=span, dt=cfg.dt_s, method=backend)
    sources["tracking"] = (f"flexjoint.simulate ({backend}, dt = {cfg.dt_s:g} s) with "
                           "FixedTimeNTSMC / FiniteTimeNTSMC (eq. 60 gains), plant at rest at "
                           "0 rad (e1(0) = η0)")
    t = fx.t
    summ["tracking"] = {}
    after = t >= PAPER_OPT_TF_S
    first = t <= 0.1
    for i, k in enumerate(keys):
        eta0, T_s = SCENARIOS[k]
        cols = {"t_s": t, "reference_deg": np.degrees(fx.reference[0, :, i])}
        for lab, r in (("fixed", fx), ("finite", fn)):
            cols[f"theta_deg_{lab}"] = np.degrees(r.x[:, i, 2])
            cols[f"E_deg_{lab}"] = np.degrees(r.E[:, i])
            cols[f"e1_deg_{lab}"] = np.degrees(r.e1[:, i])
            cols[f"e2_deg_s_{lab}"] = np.degrees(r.e2[:, i])
            cols[f"u_rad_s2_{lab}"] = r.u[:, i]
            cols[f"tau_Nm_{lab}"] = r.tau[:, i]
            cols[f"s_rad_s_{lab}"] = r.s[:, i]
        figs[k] = FigureData(
            k, f"Tracking: η0 = {eta0:g}°, ηf = {cfg.eta_f_deg:g}°, T_s = {T_s:g} s",
            f"Figure {9 + i}", {"": cols},
            {"eta0_deg": eta0, "T_s_s": T_s,
             "note": (f"Integrator {cfg.method}, dt = {cfg.dt_s:g} s. Once e1 ≈ 0 the "
                      "finite-time law (fractional powers sig(e1)^0.2, sig(e2)^0.3, infinite "
                      "gain at 0) chatters or sticks at an offset in u depending on the "
                      "integrator (see integrator_check in summary.json); the convergence "
                      "times do not depend on it.")})
        sources[k] = sources["tracking"]
        row: dict[str, Any] = {
            "eta0_deg": eta0, "T_s_s": T_s,
            # residual of the plan itself (motor exactly on ϑ̃ from rest at η0, eq. 17)
            "planned_residual_amplitude_rad": float(
                hotp_residual(PAPER_EQ58_EPS6, PAPER_OPT_TF_S, w)) * abs(etaf - math.radians(eta0)),
        }
        for lab, r in (("fixed", fx), ("finite", fn)):
            row[lab] = {
                "e1_convergence_time_s": metrics.convergence_time(t, r.e1[:, i],
                                                                  cfg.tol_e1_rad),
                "e2_convergence_time_s": metrics.first_time_below(t, r.e2[:, i],
                                                                  10 * cfg.tol_e1_rad),
                "s_reaching_time_s": metrics.reaching_time(t, r.s[:, i], cfg.tol_s),
                "s_reaching_time_coarse_s": metrics.reaching_time(t, r.s[:, i],
                                                                  10 * cfg.tol_s),
                "e1_within_xi_time_s": metrics.first_time_below(t, r.e1[:, i], cfg.xi),
                "peak_abs_u_rad_s2": float(np.max(np.abs(r.u[:, i]))),
                "peak_abs_tau_Nm": float(np.max(np.abs(r.tau[:, i]))),
                "peak_abs_tau_first_0p1s_Nm": float(np.max(np.abs(r.tau[first, i]))),
                "residual_amplitude_E_after_tf_rad": _amplitude(r.E[after, i]),
                "final_abs_e1_rad": float(abs(r.e1[-1, i])),
                "final_abs_e2_rad_s": float(abs(r.e2[-1, i])),
            }
        summ["tracking"][k] = row
    summ["tracking_dt_s"] = float(fx.metadata["dt_s"])
    # integrator cross-check: the same runs with the other backend (control held over each
    # step vs evaluated inside the RK4 stages), so that no number of the claims table is an
    # artefact of integrating the non-Lipschitz control laws
    other = _backend(next(m for m in _METHODS if m != cfg.method), True)
    note("Figs. 9-12: integrator cross-check", 0.45)
    check: dict[str, Any] = {"primary": cfg.method, "primary_backend": backend,
                             "other": other, "scenarios": keys}
    worst = 0.0
    for lab, ctrl, base in (("fixed", fixed_ctrls, fx), ("finite", cfg.finite_time(), fn)):
        alt = simulate(p, ctrl, refs, t_span=span, dt=cfg.dt_s, method=other)
        a = np.asarray(metrics.convergence_time(t, base.e1, cfg.tol_e1_rad), float)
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
    summ["integrator_check"] = check
    sources["integrator_check"] = (f"flexjoint.simulate method={other!r} vs "
                                   f"{backend!r}")
    timings["figs_9_12"] = time.perf_counter() - t0

    # ---------------------------------------------------------------- fixed-time property
    t0 = time.perf_counter()
    note("Fixed-time property: e1(0) sweep", 0.55)
    e1_0_deg = np.linspace(1.0, cfg.sweep_max_deg, cfg.n_sweep)
    ref_sw = HOTP(PAPER_EQ58_EPS6, PAPER_OPT_TF_S, math.radians(5.0), etaf)
    th0 = ref_sw.start - np.radians(e1_0_deg)
    x0 = np.stack([th0, np.zeros_like(th0), th0, np.zeros_like(th0)], axis=1)
    T_s_sweep = 1.0
    ctrl_sw = _fixed_time(cfg, T_s_sweep, "c1", doubtful)
    sw_fx = simulate(p, ctrl_sw, ref_sw, t_span=span, dt=cfg.dt_s, x0=x0, method=backend)
    note("Fixed-time property: finite-time sweep", 0.8)
    sw_fn = simulate(p, cfg.finite_time(), ref_sw, t_span=span, dt=cfg.dt_s, x0=x0,
                     method=backend)
    conv_fx = np.asarray(metrics.convergence_time(sw_fx.t, sw_fx.e1, cfg.tol_e1_rad), float)
    conv_fn = np.asarray(metrics.convergence_time(sw_fn.t, sw_fn.e1, cfg.tol_e1_rad), float)
    region_fx = np.asarray(metrics.first_time_below(sw_fx.t, sw_fx.e1, cfg.xi), float)
    if hasattr(ctrl_sw, "time_bounds"):
        bounds = dict(ctrl_sw.time_bounds(cfg.tol_e1_rad))
        bound_src = "flexjoint.FixedTimeNTSMC.time_bounds"
    else:
        bounds = fixed_time_bound(ctrl_sw, cfg.tol_e1_rad)
        bound_src = "flexjoint.experiments.reproduction.fixed_time_bound"
    bound = float(bounds["convergence_bound_s"])
    figs["fixed_time_property"] = FigureData(
        "fixed_time_property",
        f"time to |e1| < {cfg.tol_e1_rad:g} rad vs initial error (T_s = {T_s_sweep:g} s)",
        "new figure (Lemma 6, Theorem 7)",
        {"": {"e1_0_deg": e1_0_deg, "t_conv_fixed_s": conv_fx, "t_conv_finite_s": conv_fn,
              "t_within_xi_fixed_s": region_fx,
              "bound_fixed_s": np.full(e1_0_deg.shape, bound),
              "region_bound_fixed_s": np.full(e1_0_deg.shape,
                                              float(bounds["region_bound_s"]))}},
        {"T_s_s": T_s_sweep, "tol_e1_rad": cfg.tol_e1_rad, "horizon_s": cfg.t_end_s,
         "xi_rad": cfg.xi,
         "note": (f"Derived bounds ({bound_src}): reaching s = 0 within T_s = "
                  f"{bounds['reaching_s']:.3g} s (Lemma 6 with μ = α_s), then |e1| ≤ ξ within "
                  f"{bounds['sliding_outside_s']:.3g} s more (Lemma 6 with T = T_s − T_e), then "
                  f"|e1| < tol within {bounds['inside_s']:.3g} s more: "
                  f"{bounds['region_bound_s']:.3g} s and {bound:.3g} s in total, whatever "
                  "e1(0). The finite-time NTSMC has no such bound.")})
    sources["fixed_time_property"] = (
        f"flexjoint.simulate ({backend}), reference eq. 58 from 5° to 45°, plant "
        "at rest with "
        f"η = ϑ = ϑ̃(0) − e1(0); bound: {bound_src}")

    def _opt(v):
        return [None if not math.isfinite(x) else float(x) for x in np.asarray(v, float)]

    cf, cn, cr = _opt(conv_fx), _opt(conv_fn), _opt(region_fx)
    okf = [x for x in cf if x is not None]
    okn = [x for x in cn if x is not None]
    okr = [x for x in cr if x is not None]
    summ["fixed_time_property"] = {
        "T_s_s": T_s_sweep, "tol_e1_rad": cfg.tol_e1_rad, "xi_rad": cfg.xi,
        "bounds": {k: float(v) for k, v in bounds.items()}, "bound_s": bound,
        "bound_source": bound_src,
        "e1_0_deg": e1_0_deg.tolist(), "t_conv_fixed_s": cf, "t_conv_finite_s": cn,
        "t_within_xi_fixed_s": cr,
        "max_t_conv_fixed_s": max(okf) if okf else None,
        "max_t_within_xi_fixed_s": max(okr) if okr else None,
        "spread_fixed_s": (max(okf) - min(okf)) if okf else None,
        "spread_finite_s": (max(okn) - min(okn)) if okn else None,
        "n_not_converged_fixed": cf.count(None), "n_not_converged_finite": cn.count(None),
        "fixed_within_bound": bool(okf) and len(okf) == len(cf) and max(okf) <= bound,
    }
    timings["fixed_time_sweep"] = time.perf_counter() - t0

    note("claims table", 0.98)
    summ["doubtful_settings"] = doubtful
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
    ratio = mm / paper_mm
    how = f"{ratio - 1:+.0%}" if 0.5 <= ratio <= 2 else f"{ratio:.3g}× the paper's value"
    return ("reproduced" if ok else "differs",
            f"{mm:.3g} mm vs {paper_mm:g} mm at the given L = {cfg.link_length_m:g} m "
            f"({how}).")


def _claims(cfg: ReproductionConfig, s: dict[str, Any]) -> list[Claim]:
    c: list[Claim] = []
    pso, hc, tr, ft = s["pso"], s["hotp_vs_cubic"], s["tracking"], s["fixed_time_property"]
    f9, f10 = tr["fig09_track_eta5_ts1"], tr["fig10_track_eta5_ts2"]
    f11, f12 = tr["fig11_track_eta15_ts1"], tr["fig12_track_eta15_ts2"]

    a_pp = pso["amplitude_at_paper_optimum_rad"]
    v, d = _mm_verdict(cfg, a_pp, 0.002)
    c.append(Claim("A1", "Abstract", "HOTP + PSO suppress the vibration amplitude to around "
                   "0.002 mm", "0.002 mm",
                   "at the paper's optimum (2.928 s, 0.0039761): " + _mm(cfg, a_pp)
                   + f"; at flexjoint's PSO optimum (ε6 = {pso['eps6_opt']:.4g}, t_f = "
                   f"{pso['t_f_opt_s']:.4f} s): {pso['amplitude_opt_rad']:.2g} rad (an exact "
                   "zero of the residual, up to rounding)", v,
                   d + f" Move {math.degrees(pso['move_rad']):.3g}° (Case 3; the paper does not "
                   "say which move). Section 4.1 says 0.02 mm for the same optimum (factor 10)."))
    t11 = f11["fixed"]["e1_convergence_time_s"]
    c.append(Claim("A2", "Abstract", "With a large initial value the FJM tracks the optimal "
                   "trajectory within 0 to 1 s", "≤ 1 s",
                   f"|e1| < {cfg.tol_e1_rad:g} rad after {_fmt_s(t11)} (η0 = 15°, T_s = 1 s)",
                   "reproduced" if t11 is not None and t11 <= 1.0 else "differs",
                   "Convergence time = last exit of |e1| from the tolerance band."))
    sp_fx, sp_fn = ft["spread_fixed_s"], ft["spread_finite_s"]
    ok = sp_fx is not None and (sp_fn is None or ft["n_not_converged_finite"] > 0
                                or sp_fx < sp_fn)
    c.append(Claim("A3", "Abstract / §4.2", "The convergence of the fixed-time NTSMC does not "
                   "depend on the initial value (finite-time NTSMC does)", "qualitative",
                   f"over e1(0) = 1-{cfg.sweep_max_deg:g}°: fixed-time convergence times spread "
                   f"{_fmt_s(sp_fx)}, max {_fmt_s(ft['max_t_conv_fixed_s'])} (derived bound "
                   f"{ft['bound_s']:.3f} s, {ft['bound_source'].rsplit('.', 1)[-1]}); "
                   f"finite-time spread {_fmt_s(sp_fn)}, "
                   f"{ft['n_not_converged_finite']} of {len(ft['e1_0_deg'])} not converged "
                   f"within {cfg.t_end_s:g} s",
                   "reproduced" if ok and ft["fixed_within_bound"] else "differs",
                   "Fixed time means bounded by a constant, not constant: the fixed-time "
                   "times still vary with e1(0) but stay below the bound."))
    c3 = s["case3"]
    ok = (c3["hotp_acceleration_at_start_rad_s2"] < 1e-9
          and c3["cubic_acceleration_at_start_rad_s2"] > 1e-3)
    c.append(Claim("S1", "§4.1 Fig. 7", "The HOTP acceleration is continuous; the cubic "
                   "spline's acceleration jumps", "qualitative",
                   f"acceleration step at t = 0: HOTP "
                   f"{c3['hotp_acceleration_at_start_rad_s2']:.2g} rad/s², cubic "
                   f"{c3['cubic_acceleration_at_start_rad_s2']:.3g} rad/s² (= 6Δ/t_f²)",
                   "reproduced" if ok else "differs"))
    mr = s["monotone_eps6_interval"]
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
    amps = [r["residual_amplitude_normalized"] for r in t2]
    best_idx = int(np.argmin(amps))
    c.append(Claim("S5", "§4.1 Fig. 8(b)", "Among the Table 2 parameters, (t_f, ε6) = "
                   "(2.928, 0.0039761) gives the smallest residual vibration",
                   "(2.928, 0.0039761) best",
                   "normalised amplitude A: " + ", ".join(
                       f"({r['t_f_s']:g} s, {r['eps6']:g}): "
                       f"{r['residual_amplitude_normalized']:.3g}" for r in t2),
                   "reproduced" if best_idx == 2 else "differs",
                   "Corrected closed form of eq. 45; the time-domain simulations (linear eq. 17 "
                   "and the nonlinear plant) agree to 1e-9 (summary.json table2). The literal "
                   "eq. 45 gives " + ", ".join(f"{r['eq45_literal_normalized']:.3g}" for r in t2)
                   + " (not an amplitude: > 1 for a unit move)."))
    ratio = hc["ratio_cubic_over_hotp"]
    c.append(Claim("S6", "§4.1 Fig. 8(c)", "Residual vibration: cubic spline about 1.8 mm, "
                   "HOTP only 0.02 mm", "1.8 mm vs 0.02 mm (ratio 90)",
                   f"cubic {hc['cubic_amplitude_rad']:.3g} rad vs HOTP "
                   f"{hc['hotp_amplitude_rad']:.3g} rad (ratio {ratio:.3g}) at t_f = 2.928 s, "
                   f"move {math.degrees(hc['move_rad']):.3g}°",
                   "differs" if abs(ratio - 90) > 0.25 * 90 else "reproduced",
                   f"The ratio does not depend on the link length; flexjoint's is {ratio:.3g}"
                   " vs the paper's 90. " + _mm_verdict(cfg, hc["cubic_amplitude_rad"], 1.8)[1]))
    t9 = f9["fixed"]["e1_convergence_time_s"]
    c.append(Claim("T1", "§4.2 Fig. 9(a)", "η0 = 5°, T_s = 1 s: the fixed-time NTSMC tracks "
                   "the optimal trajectory at 0.5 s", "0.5 s",
                   f"{_fmt_s(t9)} (|e1| < {cfg.tol_e1_rad:g} rad)",
                   "reproduced" if t9 is not None and abs(t9 - 0.5) <= 0.2 else "differs",
                   "Tolerance-dependent: the paper does not state one (±0.2 s accepted)."))
    e2t = f9["fixed"]["e2_convergence_time_s"]
    ok = t9 is not None and t9 <= 1.0 and e2t is not None and e2t <= 1.0
    c.append(Claim("T2", "§4.2 Fig. 9(c, d)", "η0 = 5°, T_s = 1 s: e1 and e2 converge to 0 "
                   "within 1 s", "≤ 1 s",
                   f"e1 {_fmt_s(t9)}, e2 {_fmt_s(e2t)} (|e2| < {10 * cfg.tol_e1_rad:g} rad/s)",
                   "reproduced" if ok else "differs"))
    st = f9["fixed"]["s_reaching_time_s"]
    c.append(Claim("T3", "§4.2 Fig. 9(f)", "η0 = 5°, T_s = 1 s: the sliding surface converges "
                   "to 0 within 0.3 s", "≤ 0.3 s",
                   f"|s| < {cfg.tol_s:g} rad/s after {_fmt_s(st)}",
                   "reproduced" if st is not None and st <= 0.3 else "differs",
                   "The reaching law of eq. 54 only guarantees s = 0 by T_s (Lemma 6)."))
    st2 = f10["fixed"]["s_reaching_time_s"]
    st2c = f10["fixed"]["s_reaching_time_coarse_s"]
    c.append(Claim("T3b", "§4.2 Fig. 10(f)", "η0 = 5°, T_s = 2 s: the sliding surface converges "
                   "to 0 at T_e = 0.3 s", "0.3 s",
                   f"|s| < {cfg.tol_s:g} rad/s after {_fmt_s(st2)} "
                   f"(|s| < {10 * cfg.tol_s:g} rad/s after {_fmt_s(st2c)})",
                   "reproduced" if st2 is not None and st2 <= 0.3 else "differs",
                   "T_e does not enter the reaching law of eq. 54 (gain π/(2T_sα_s)); the "
                   "reaching time grows with T_s (longer at T_s = 2 s than at 1 s), and nothing "
                   "in the design ties it to T_e; by how much it differs depends on the "
                   "tolerance, which the paper does not state."))
    ra = f9["fixed"]["residual_amplitude_E_after_tf_rad"]
    v, d = _mm_verdict(cfg, ra, 0.5)
    c.append(Claim("T4", "§4.2 Fig. 9(b)", "η0 = 5°: residual vibration amplitude 0.5 mm",
                   "0.5 mm", _mm(cfg, ra) + " (half peak-to-peak of E = η − ϑ after t_f)",
                   v, d))
    plan_r = f9["planned_residual_amplitude_rad"]
    ok = abs(ra - plan_r) <= 0.5 * plan_r
    c.append(Claim("T4b", "§4.2 Fig. 9(b)", "The residual vibration of the FJM remains "
                   "consistent with the optimal trajectory's vibration", "consistent",
                   f"tracking (η0 = 5°, T_s = 1 s): {ra:.3g} rad (fixed-time), "
                   f"{f9['finite']['residual_amplitude_E_after_tf_rad']:.3g} rad (finite-time) "
                   f"vs the plan's own residual {plan_r:.3g} rad",
                   "reproduced" if ok else "differs",
                   f"{ra / plan_r:.3g}× the plan's residual: the plant starts at rest at 0 "
                   "(e1(0) = η0), and the fast catch-up of the motor excites the undamped "
                   "link; the vibration-optimal plan only helps once the motor is on it."))
    t10 = f10["fixed"]["e1_convergence_time_s"]
    c.append(Claim("T5", "§4.2 Fig. 10(a)", "η0 = 5°, T_s = 2 s: tracks the optimal trajectory "
                   "at 1.2 s", "1.2 s", _fmt_s(t10),
                   "reproduced" if t10 is not None and abs(t10 - 1.2) <= 0.2 else "differs"))
    ok = t10 is not None and t10 <= 2.0
    c.append(Claim("T6", "§4.2 Fig. 10(c, d)", "η0 = 5°, T_s = 2 s: e1, e2 converge within "
                   "2 s", "≤ 2 s", f"e1 {_fmt_s(t10)}, e2 "
                   f"{_fmt_s(f10['fixed']['e2_convergence_time_s'])}",
                   "reproduced" if ok else "differs"))
    ok = all(r["fixed"]["e1_convergence_time_s"] is not None
             and r["fixed"]["e1_convergence_time_s"] <= r["T_s_s"] for r in (f11, f12))
    c.append(Claim("T7", "§4.2 Figs. 11-12", "η0 = 15°: the fixed-time NTSMC still converges "
                   "within the fixed time T_s", "≤ T_s",
                   f"T_s = 1 s: {_fmt_s(f11['fixed']['e1_convergence_time_s'])}; T_s = 2 s: "
                   f"{_fmt_s(f12['fixed']['e1_convergence_time_s'])}",
                   "reproduced" if ok else "differs"))
    fn11 = f11["finite"]["e1_convergence_time_s"]
    c.append(Claim("T8", "§4.2 Figs. 11-12", "η0 = 15°: the finite-time NTSMC converges only "
                   "within 4 s", "≈ 4 s",
                   f"{_fmt_s(fn11)} (η0 = 5°: "
                   f"{_fmt_s(f9['finite']['e1_convergence_time_s'])})",
                   "reproduced" if fn11 is not None and abs(fn11 - 4.0) <= 1.0 else "differs",
                   "Finite-time gains of eq. 60, smoothed sign ω = 30, integral state 0 at "
                   f"t = 0. Cross-check with {s['integrator_check']['other']}: "
                   f"{_fmt_s(s['integrator_check']['finite']['other_s'][2])}."))
    ra15 = f11["fixed"]["residual_amplitude_E_after_tf_rad"]
    v, d = _mm_verdict(cfg, ra15, 0.05)
    c.append(Claim("T9", "§4.2", "η0 = 15°: the vibration amplitude decreases to 0.05 mm",
                   "0.05 mm", _mm(cfg, ra15), v,
                   d + f" Ratio to the η0 = 5° case: flexjoint {ra15 / ra:.3g}, paper 0.1."))
    pk = [(r["fixed"]["peak_abs_tau_first_0p1s_Nm"], r["finite"]["peak_abs_tau_first_0p1s_Nm"])
          for r in (f9, f10, f11, f12)]
    n_ok = sum(a < b for a, b in pk)
    ok = n_ok == len(pk)
    c.append(Claim("T10", "§1 contribution (3)", "The fixed-time NTSMC has smaller initial "
                   "control peaks than the finite-time NTSMC", "qualitative",
                   f"smaller in {n_ok} of {len(pk)} scenarios; peak |τ| in the first 0.1 s, "
                   "fixed vs finite [N·m]: " + "; ".join(f"{a:.3g} vs {b:.3g}" for a, b in pk),
                   "reproduced" if ok else "differs",
                   "Scenarios in the order of Figs. 9-12 (η0 = 5°/5°/15°/15°, T_s = 1/2/1/2 s). "
                   "The fixed-time reaching gain π/(2 T_s α_s) grows as T_s shrinks, so the "
                   "peak is larger than the finite-time one at η0 = 15°, T_s = 1 s."))
    ok4 = all(r["fixed"]["e1_within_xi_time_s"] is not None
              and r["fixed"]["e1_within_xi_time_s"] <= r["T_s_s"] for r in (f9, f10, f11, f12))
    big = [(e, t) for e, t in zip(ft["e1_0_deg"], ft["t_within_xi_fixed_s"], strict=True)
           if math.radians(e) > cfg.xi]
    ok_big = all(t is not None and t <= ft["T_s_s"] for _, t in big)
    worst = max((t for _, t in big if t is not None), default=None)
    c.append(Claim("T11", "§3.3 Theorem 7", "|e1| ≤ ξ for t ≥ T_s (fixed time)", "≤ T_s",
                   ("holds in the four scenarios (trivially: e1(0) = 5°, 15° < ξ = "
                    f"{math.degrees(cfg.xi):.1f}°); sweep with e1(0) > ξ: max time to |e1| ≤ ξ "
                    f"{_fmt_s(worst)} at T_s = {ft['T_s_s']:g} s; derived bound "
                    f"{ft['bounds']['region_bound_s']:.3f} s"),
                   "reproduced" if ok4 and ok_big else "differs",
                   "The proof's reaching and sliding phases are sequential: the provable bound "
                   "is T_s + (sliding time outside ξ), not T_s. ξ = 0.55 also violates the "
                   "paper's own ξ ∈ (0, 1/e) (flexjoint warns: "
                   f"{len(s['doubtful_settings'])} doubtful-setting warning(s) recorded)."))
    c.append(Claim("C1", "§5 Conclusion", "The method reduces the vibration between joint and "
                   "motor trajectory and improves the control precision", "qualitative",
                   "covered by S5, S6, T1-T10; no quantitative statement in the conclusion",
                   "cannot be checked", "No number is given."))
    return c
