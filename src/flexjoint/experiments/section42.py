"""Section 4.2 of the paper as data: the eight tracking scenarios and the e1(0) sweep.

* :func:`run_scenarios`: η0 ∈ {5°, 15°} × T_s ∈ {1, 2} s with the fixed-time NTSMC plus
  η0 ∈ {5°, 15°} with the finite-time NTSMC, reference = optimal HOTP of eq. 58, 0-5 s.
  Initial condition: plant at rest at 0 rad, so e1(0) = η0 (the paper's "initial value of
  the trajectory" read as the initial tracking error).
* :func:`run_sweep`: convergence time vs e1(0) (log-spaced in [0.01, 2] rad) for both
  controllers at T_s = 1 s, next to the bounds of :meth:`FixedTimeNTSMC.time_bounds`.

Pure numerics (no printing, plotting or files). Runs are batched: one :func:`simulate`
call per controller type.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flexjoint.analysis import metrics as M
from flexjoint.control import FiniteTimeNTSMC, FixedTimeNTSMC
from flexjoint.errors import (
    DoubtfulSettingWarning,
    InvalidParameterError,
    check_int,
    check_positive,
)
from flexjoint.experiments._simulate import simulate_model as simulate
from flexjoint.models.params import JointParams
from flexjoint.simulation import SimulationResult
from flexjoint.trajectories import HOTP

__all__ = [
    "PAPER_EPS6",
    "PAPER_TF_S",
    "ScenarioRun",
    "Section42Result",
    "SweepResult",
    "paper_reference",
    "paper_fixed_time",
    "run_scenarios",
    "run_sweep",
]

#: optimal HOTP of eq. 58
PAPER_EPS6 = 4.2146e-3
PAPER_TF_S = 2.928


def paper_reference(eta0_deg: float, etaf_deg: float = 45.0, *, eps6: float = PAPER_EPS6,
                    t_f: float = PAPER_TF_S) -> HOTP:
    """The reference of eq. 58 from ``eta0_deg`` to ``etaf_deg`` (degrees in, rad inside)."""
    return HOTP(eps6, t_f, math.radians(eta0_deg), math.radians(etaf_deg))


def paper_fixed_time(T_s: float = 1.0, *, fe1: str = "c1", **gains) -> FixedTimeNTSMC:
    """§4.2 fixed-time gains (α = 0.6, ξ = 0.55, T_e = 0.3, α_s = 0.1); the warning about the
    paper's own ξ = 0.55 (outside (0, 1/e)) is silenced here because it is the paper's."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        return FixedTimeNTSMC(T_s=T_s, fe1=fe1, **gains)


@dataclass(frozen=True, eq=False)
class ScenarioRun:
    """One §4.2 run: inputs, the full time histories and the metrics."""

    controller: str
    eta0_deg: float
    etaf_deg: float
    T_s_s: float | None
    result: SimulationResult
    metrics: dict[str, Any]

    @property
    def label(self) -> str:
        ts = f", T_s = {self.T_s_s:g} s" if self.T_s_s is not None else ""
        return f"{self.controller}, η0 = {self.eta0_deg:g}°{ts}"

    def to_dict(self) -> dict[str, Any]:
        return {"controller": self.controller, "eta0_deg": self.eta0_deg,
                "etaf_deg": self.etaf_deg, "T_s_s": self.T_s_s, "label": self.label,
                **self.metrics}


@dataclass(frozen=True, eq=False)
class Section42Result:
    """The eight runs (fixed-time first, in η0-major order) and the settings used."""

    runs: tuple[ScenarioRun, ...]
    settings: dict[str, Any] = field(default_factory=dict)

    def table(self) -> list[dict[str, Any]]:
        """One row per run (JSON-friendly)."""
        return [r.to_dict() for r in self.runs]

    def find(self, controller: str, eta0_deg: float, T_s: float | None = None) -> ScenarioRun:
        for r in self.runs:
            if r.controller == controller and r.eta0_deg == eta0_deg and (
                    controller != "fixed-time" or r.T_s_s == T_s):
                return r
        raise InvalidParameterError(
            f"no run for controller={controller!r}, eta0_deg={eta0_deg!r}, T_s={T_s!r}")

    def to_dict(self) -> dict[str, Any]:
        return {"settings": self.settings, "runs": self.table()}


def _metrics(res: SimulationResult, t_f: float, tol: float, xi: float) -> dict[str, Any]:
    m = M.tracking_metrics(res, t_f, tol=tol)
    m["region_time_s"] = M.first_time_below(res.t, res.e1, xi)   # |e1| < ξ (Theorem 7)
    m["e1_0_rad"] = float(res.e1[0])
    return m


def run_scenarios(*, params: JointParams | None = None, eta0_deg=(5.0, 15.0),
                  T_s_values=(1.0, 2.0), etaf_deg: float = 45.0, eps6: float = PAPER_EPS6,
                  t_f: float = PAPER_TF_S, duration: float = 5.0, dt: float = 1e-4,
                  save_every: int = 10, method: str = "rk4", tol: float = 1e-3,
                  fe1: str = "c1", gravity_compensation: bool = False,
                  finite_time: FiniteTimeNTSMC | None = None) -> Section42Result:
    """The §4.2 scenarios (default: the paper's 8 runs over 0-5 s at dt = 1e-4 s).

    Returns
    -------
    Section42Result
        ``runs`` = fixed-time runs (for each η0, each T_s) then finite-time runs (each η0).
    """
    params = JointParams.paper() if params is None else params
    duration = check_positive("duration", duration, unit="s")
    eta0s = [float(e) for e in eta0_deg]
    tss = [float(t) for t in T_s_values]
    if not eta0s:
        raise InvalidParameterError("eta0_deg must hold at least one angle")
    fin = FiniteTimeNTSMC() if finite_time is None else finite_time
    refs = {e: paper_reference(e, etaf_deg, eps6=eps6, t_f=t_f) for e in eta0s}
    opts = dict(t_span=(0.0, duration), dt=dt, save_every=save_every, solver=method,
                feedforward="static" if gravity_compensation else "none")
    runs: list[ScenarioRun] = []
    xi = paper_fixed_time(1.0).xi if not tss else paper_fixed_time(max(tss), fe1=fe1).xi
    if tss:
        combos = [(e, ts) for e in eta0s for ts in tss]
        ctrls = [paper_fixed_time(ts, fe1=fe1) for _e, ts in combos]
        res = simulate(params, ctrls, [refs[e] for e, _ in combos], **opts)
        for i, (e, ts) in enumerate(combos):
            r = res[i]
            runs.append(ScenarioRun("fixed-time", e, float(etaf_deg), ts, r,
                                    _metrics(r, t_f, tol, xi)))
    res = simulate(params, [fin] * len(eta0s), [refs[e] for e in eta0s], **opts)
    for i, e in enumerate(eta0s):
        r = res[i]
        runs.append(ScenarioRun("finite-time", e, float(etaf_deg), None, r,
                                _metrics(r, t_f, tol, xi)))
    settings = {"eta0_deg": eta0s, "T_s_values_s": tss, "etaf_deg": float(etaf_deg),
                "eps6": eps6, "t_f_s": t_f, "duration_s": duration, "dt_s": dt,
                "save_every": save_every, "method": method, "tol_rad": tol, "fe1": fe1,
                "gravity_compensation": gravity_compensation,
                "initial_condition": "plant at rest at 0 rad: e1(0) = eta0",
                "finite_time_gains": fin.to_dict(),
                "fixed_time_gains": paper_fixed_time(1.0, fe1=fe1).to_dict() | {"T_s": tss}}
    return Section42Result(tuple(runs), settings)


@dataclass(frozen=True, eq=False)
class SweepResult:
    """Convergence time vs initial error for both controllers (NaN = not within horizon)."""

    e1_0_rad: np.ndarray
    convergence_time_fixed_s: np.ndarray
    convergence_time_finite_s: np.ndarray
    region_time_fixed_s: np.ndarray
    reaching_time_fixed_s: np.ndarray
    peak_torque_fixed_Nm: np.ndarray
    peak_torque_finite_Nm: np.ndarray
    bounds: dict[str, float]
    settings: dict[str, Any]

    def table(self) -> list[dict[str, Any]]:
        """Rows with ``None`` for 'did not converge within the horizon'."""
        def f(v):
            return None if not np.isfinite(v) else float(v)
        return [{"e1_0_rad": float(self.e1_0_rad[i]),
                 "convergence_time_fixed_s": f(self.convergence_time_fixed_s[i]),
                 "convergence_time_finite_s": f(self.convergence_time_finite_s[i]),
                 "region_time_fixed_s": f(self.region_time_fixed_s[i]),
                 "reaching_time_fixed_s": f(self.reaching_time_fixed_s[i]),
                 "peak_torque_fixed_Nm": f(self.peak_torque_fixed_Nm[i]),
                 "peak_torque_finite_Nm": f(self.peak_torque_finite_Nm[i])}
                for i in range(self.e1_0_rad.size)]

    def to_dict(self) -> dict[str, Any]:
        return {"settings": self.settings, "bounds": self.bounds, "rows": self.table()}


def run_sweep(*, params: JointParams | None = None, e1_0_rad=None, n: int = 12,
              e1_range=(0.01, 2.0), T_s: float = 1.0, duration: float = 10.0,
              dt: float = 1e-3, save_every: int = 1, method: str = "rk4",
              tol: float = 1e-3, fe1: str = "c1", reference_eta0_deg: float = 5.0,
              etaf_deg: float = 45.0) -> SweepResult:
    """Sweep the initial tracking error e1(0) for both controllers (fixed-time at ``T_s``).

    The reference is the eq.-58 HOTP from ``reference_eta0_deg`` to ``etaf_deg``; the plant
    starts at rest with η(0) = ϑ(0) = ϑ̃(0) - e1(0) (relaxed spring), so only e1(0) varies.
    Default step 1 ms over 10 s (the convergence times agree with dt = 1e-4 s to the 1 ms
    output resolution; see the errata).
    """
    params = JointParams.paper() if params is None else params
    if e1_0_rad is None:
        n = check_int("n", n, minimum=2)
        lo, hi = (check_positive("e1_range[0]", e1_range[0]),
                  check_positive("e1_range[1]", e1_range[1]))
        e1_0 = np.geomspace(lo, hi, n)
    else:
        e1_0 = np.atleast_1d(np.asarray(e1_0_rad, dtype=float))
        if e1_0.ndim != 1 or not np.all(np.isfinite(e1_0)):
            raise InvalidParameterError("e1_0_rad must be a 1-D sequence of finite angles [rad]")
    ref = paper_reference(reference_eta0_deg, etaf_deg)
    th0 = ref.start - e1_0
    x0 = np.stack([th0, np.zeros_like(th0), th0, np.zeros_like(th0)], axis=1)
    opts = dict(t_span=(0.0, duration), dt=dt, save_every=save_every, solver=method, x0=x0)
    fx = paper_fixed_time(T_s, fe1=fe1)
    rf = simulate(params, fx, ref, **opts)
    rn = simulate(params, FiniteTimeNTSMC(), ref, **opts)

    def nan(v):
        return np.asarray(np.nan if v is None else v, dtype=float)

    return SweepResult(
        e1_0_rad=e1_0,
        convergence_time_fixed_s=nan(M.convergence_time(rf.t, rf.e1, tol)),
        convergence_time_finite_s=nan(M.convergence_time(rn.t, rn.e1, tol)),
        region_time_fixed_s=nan(M.first_time_below(rf.t, rf.e1, fx.xi)),
        reaching_time_fixed_s=nan(M.reaching_time(rf.t, rf.s, tol)),
        peak_torque_fixed_Nm=np.max(np.abs(rf.tau), axis=0),
        peak_torque_finite_Nm=np.max(np.abs(rn.tau), axis=0),
        bounds=fx.time_bounds(tol),
        settings={"T_s_s": T_s, "duration_s": duration, "dt_s": dt, "save_every": save_every,
                  "method": method, "tol_rad": tol, "fe1": fe1,
                  "reference": f"HOTP eq. 58 from {reference_eta0_deg:g} deg to {etaf_deg:g} deg",
                  "initial_condition": "plant at rest, eta(0) = theta(0) = ref(0) - e1(0)",
                  "fixed_time_gains": fx.to_dict(), "finite_time_gains":
                  FiniteTimeNTSMC().to_dict()},
    )
