"""Settings of a reproduction run and the constants every builder shares."""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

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
from flexjoint.experiments.section41 import EQ58_EPS6, PAPER_OPTIMUM
from flexjoint.simulation import available_backends

__all__ = ["ReproductionConfig", "FIGURE_KEYS", "SCENARIOS", "PAPER_OPT_EPS6",
           "PAPER_OPT_TF_S", "PAPER_EQ58_EPS6"]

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

#: the four tracking scenarios of section 4.2: figure key -> (η0 [deg], T_s [s])
SCENARIOS: dict[str, tuple[float, float]] = {
    "fig09_track_eta5_ts1": (5.0, 1.0),
    "fig10_track_eta5_ts2": (5.0, 2.0),
    "fig11_track_eta15_ts1": (15.0, 1.0),
    "fig12_track_eta15_ts2": (15.0, 2.0),
}

#: tracking integrators (flexjoint.simulate backends); the first is the default
METHODS = ("rk4-zoh", "rk4")
#: compiled kernels running the same integrator (flexjoint._compiled.closed_loop; equal to the
#: numpy backend to rounding on these runs, tested in tests/test_kernels.py)
_COMPILED = {"rk4-zoh": "rk4-zoh-compiled", "rk4": "rk4-compiled"}


def backend_for(method: str, compiled: bool) -> str:
    """The :func:`flexjoint.simulate` backend that runs ``method`` (compiled when available)."""
    fast = _COMPILED.get(method)
    if compiled and fast is not None and fast in available_backends():
        return fast
    return method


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
    pso_seeds : int
        Number of seeds (``seed``, ``seed + 1``, ...) over which the distribution of the
        PSO's iterations-to-converge is reported (claim S4; default 20; quick 8).
    tol_e1_rad, tol_s : float
        Tolerances defining "converged" for e1 [rad] and s [rad/s] (the paper gives none).
    tol_e2_rad_s : float
        Tolerance defining "converged" for e2 [rad/s] (claims and errata use this one).
    eta_f_deg : float
        Target angle of the tracking runs [deg] (paper: 45).
    alpha, xi, T_e_s, alpha_s : float
        Fixed-time NTSMC gains of section 4.2 (0.6, 0.55, 0.3 s, 0.1).
    q1, q2, alpha1, alpha2, kappa1, kappa2, omega_sgn : float
        Finite-time NTSMC gains of eq. 60 and the slope of the smoothed sign.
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
    pso_seeds: int = 0
    tol_e1_rad: float = 1e-3
    tol_s: float = 1e-3
    tol_e2_rad_s: float = 1e-3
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
                    "n_sweep": 4 if q else 16, "pso_iterations": 15 if q else 60,
                    "pso_seeds": 8 if q else 20}
        for name, default in defaults.items():
            if not getattr(self, name):
                set_(self, name, default)
        set_(self, "dt_s", check_in_range("dt_s", self.dt_s, 0.0, 0.01, hi_open=False,
                                          unit="s", hint="use a step of at most 0.01 s"))
        if self.method not in METHODS:
            raise InvalidParameterError(
                f"method must be one of {', '.join(map(repr, METHODS))}, got {self.method!r}")
        set_(self, "t_end_s", check_in_range("t_end_s", self.t_end_s, 3.0, 60.0,
                                             lo_open=False, hi_open=False, unit="s"))
        set_(self, "n_sweep", check_int("n_sweep", self.n_sweep, minimum=2))
        set_(self, "sweep_max_deg", check_in_range("sweep_max_deg", self.sweep_max_deg,
                                                   1.0, 90.0, hi_open=False, unit="deg"))
        set_(self, "pso_particles", check_int("pso_particles", self.pso_particles, minimum=2))
        set_(self, "pso_iterations", check_int("pso_iterations", self.pso_iterations,
                                               minimum=1))
        set_(self, "pso_seeds", check_int("pso_seeds", self.pso_seeds, minimum=1))
        for name in ("tol_e1_rad", "tol_s", "tol_e2_rad_s", "T_e_s", "xi", "q1", "q2",
                     "kappa1", "kappa2", "omega_sgn"):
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

    def fixed_time(self, T_s: float, fe1: str = "c1",
                   caught: list[str] | None = None) -> FixedTimeNTSMC:
        """The section-4.2 fixed-time controller for ``T_s`` [s].

        Its :class:`~flexjoint.errors.DoubtfulSettingWarning` (ξ = 0.55 is outside the
        paper's own (0, 1/e)) is recorded in ``caught`` instead of raised."""
        with warnings.catch_warnings(record=True) as rec:
            warnings.simplefilter("always", DoubtfulSettingWarning)
            ctrl = FixedTimeNTSMC(alpha=self.alpha, xi=self.xi, T_e=self.T_e_s, T_s=T_s,
                                  alpha_s=self.alpha_s, fe1=fe1)
        if caught is not None:
            for w in rec:
                msg = str(w.message)
                if msg not in caught:
                    caught.append(msg)
        return ctrl

