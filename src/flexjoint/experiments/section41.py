"""Section 4.1 of the paper as data: Cases 1-3 (Figs. 5-7), Table 2, the PSO optimum (Fig. 8).

Everything is returned as plain frozen dataclasses of numpy arrays (radians, seconds); the
presentation layer plots them. No I/O.

* Figs. 5-7 use the HOTP of eq. 56 (ε3 = 9, ε4 = −12, ε5 = 3, ε6 = 1, which is eq. 47
  with ε6 = 1) and, in Fig. 7, the rest-to-rest cubic of ref. [10].
* Table 2 lists four (t_f, ε6) points; each is evaluated with the corrected closed form,
  the literal eq. 45, and two numerical simulations (eq. 17; full nonlinear plant with the
  eq. 18 motor).
* Fig. 8a: PSO convergence of the corrected objective; Fig. 8b/8c: link deviation
  ``η − ηf`` after ``t_f`` for the optimum, the Table 2 points, the paper's optimum and
  the cubic (closed form, eq. 17).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from flexjoint.analysis.vibration import (
    eq45_literal,
    quintic_zero_times,
    residual_response,
    residual_vibration,
    simulate_residual,
)
from flexjoint.errors import InvalidTypeError, check_int, check_positive
from flexjoint.models.params import JointParams
from flexjoint.optimize import HOTPOptimum, optimize_hotp
from flexjoint.trajectories import HOTP, Cubic

__all__ = [
    "EPS6_FIGS_5_7",
    "PAPER_OPTIMUM",
    "EQ58_EPS6",
    "TABLE2_POINTS",
    "TrajectoryCurve",
    "case1_trajectories",
    "case2_trajectories",
    "case3_trajectories",
    "Table2Row",
    "table2",
    "ResidualSeries",
    "residual_time_series",
    "Section41Results",
    "run_section41",
]

#: ε6 of eq. 56 (Figs. 5-7)
EPS6_FIGS_5_7 = 1.0
#: the paper's PSO optimum (section 4.1): (ε6, t_f [s])
PAPER_OPTIMUM = (0.0039761, 2.928)
#: the ε6 printed in eq. 58 for the tracking experiments (differs from PAPER_OPTIMUM)
EQ58_EPS6 = 4.2146e-3
#: Table 2: (t_f [s], ε6)
TABLE2_POINTS = ((0.56, 1.0), (1.87, 0.05), (2.928, 0.0039761), (3.67, 0.01))
#: default move of Case 3 / Fig. 8 [rad]
CASE3_MOVE = (0.0, math.radians(10.0))
_DEG10 = math.radians(10.0)
_DEG45 = math.radians(45.0)
#: Case 2 initial angles [rad] (0° to 10°)
CASE2_ETA0 = tuple(math.radians(a) for a in (0.0, 2.5, 5.0, 7.5, 10.0))


def _params(params) -> JointParams:
    if params is None:
        return JointParams.paper()
    if not isinstance(params, JointParams):
        raise InvalidTypeError(
            f"params must be a JointParams or None, got {type(params).__name__}"
        )
    return params


@dataclass(frozen=True)
class TrajectoryCurve:
    """One planned motor trajectory sampled on ``[0, t_f]`` (rad, rad/s, rad/s²)."""

    label: str
    kind: str  # "hotp" or "cubic"
    eps6: float | None
    t_f: float
    eta0: float
    etaf: float
    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray

    def to_dict(self) -> dict:
        return {
            "label": self.label, "kind": self.kind, "eps6": self.eps6, "t_f_s": self.t_f,
            "eta0_rad": self.eta0, "etaf_rad": self.etaf, "t_s": self.t.tolist(),
            "position_rad": self.position.tolist(), "velocity_rad_s": self.velocity.tolist(),
            "acceleration_rad_s2": self.acceleration.tolist(),
        }


def _curve(traj, label: str, kind: str, eps6, n_points: int) -> TrajectoryCurve:
    t = np.linspace(0.0, traj.t_f, n_points)
    d = traj.evaluate(t, order=2)
    return TrajectoryCurve(label=label, kind=kind, eps6=eps6, t_f=traj.t_f, eta0=traj.start,
                           etaf=traj.end, t=t, position=d[0], velocity=d[1],
                           acceleration=d[2])


def case1_trajectories(*, t_f_values=(3.0, 3.5, 4.0, 4.5, 5.0), eta0=_DEG10,
                       etaf=_DEG45, eps6=EPS6_FIGS_5_7,
                       n_points: int = 301) -> list[TrajectoryCurve]:
    """Case 1 (Fig. 5): η0 = 10°, ηf = 45°, t_f from 3 to 5 s (angles in rad)."""
    n_points = check_int("n_points", n_points, minimum=2)
    return [_curve(HOTP(eps6, check_positive("t_f", tf, unit="s"), eta0, etaf),
                   f"t_f = {tf:g} s", "hotp", eps6, n_points) for tf in t_f_values]


def case2_trajectories(*, eta0_values=CASE2_ETA0, etaf=_DEG45, t_f: float = 3.0, eps6=EPS6_FIGS_5_7,
                       n_points: int = 301) -> list[TrajectoryCurve]:
    """Case 2 (Fig. 6): ηf = 45°, t_f = 3 s, η0 from 0° to 10° (angles in rad)."""
    n_points = check_int("n_points", n_points, minimum=2)
    return [_curve(HOTP(eps6, t_f, e0, etaf), f"eta0 = {math.degrees(e0):g} deg", "hotp",
                   eps6, n_points) for e0 in eta0_values]


def case3_trajectories(*, eta0=CASE3_MOVE[0], etaf=CASE3_MOVE[1], t_f: float = 3.0,
                       eps6=EPS6_FIGS_5_7, n_points: int = 301) -> list[TrajectoryCurve]:
    """Case 3 (Fig. 7): η0 = 0°, ηf = 10°, t_f = 3 s, HOTP (eq. 56) vs cubic of ref. [10]."""
    n_points = check_int("n_points", n_points, minimum=2)
    return [
        _curve(HOTP(eps6, t_f, eta0, etaf), f"HOTP (eps6 = {eps6:g})", "hotp", eps6, n_points),
        _curve(Cubic(t_f, eta0, etaf), "cubic spline [10]", "cubic", None, n_points),
    ]


@dataclass(frozen=True)
class Table2Row:
    """Residual amplitude at one Table 2 point, per unit move [-] unless noted."""

    t_f: float
    eps6: float
    closed_form: float
    eq45_literal: float
    eq45_first_line: float
    simulated: float
    simulated_gravity: float
    case3_rad: float  # closed form for the Case 3 move (0° -> 10°) [rad]

    def to_dict(self) -> dict:
        return {
            "t_f_s": self.t_f, "eps6": self.eps6,
            "residual_amplitude_normalized": self.closed_form,
            "eq45_literal_normalized": self.eq45_literal,
            "eq45_first_line_normalized": self.eq45_first_line,
            "simulated_residual_amplitude_normalized": self.simulated,
            "simulated_gravity_residual_amplitude_normalized": self.simulated_gravity,
            "case3_residual_amplitude_rad": self.case3_rad,
            "case3_residual_amplitude_deg": math.degrees(self.case3_rad),
        }


def table2(params=None, *, points=TABLE2_POINTS, move=CASE3_MOVE) -> list[Table2Row]:
    """Table 2's (t_f, ε6) points: corrected closed form vs literal eq. 45 vs simulation.

    The gravity simulation uses the move ``move`` (rad) so that ``sin η`` matters.
    """
    p = _params(params)
    rows = []
    for tf, e6 in points:
        traj = HOTP(e6, tf, move[0], move[1])
        cf = residual_vibration(traj, p)
        rows.append(Table2Row(
            t_f=float(tf), eps6=float(e6), closed_form=cf.normalized,
            eq45_literal=float(eq45_literal(e6, tf, p.omega)),
            eq45_first_line=float(eq45_literal(e6, tf, p.omega, reading="first_line")),
            simulated=simulate_residual(traj, p).normalized,
            simulated_gravity=simulate_residual(traj, p, gravity=True).normalized,
            case3_rad=cf.rad,
        ))
    return rows


@dataclass(frozen=True)
class ResidualSeries:
    """Link deviation ``η − ηf`` [rad] after ``t_f`` (time axis ``t − t_f`` [s])."""

    label: str
    kind: str
    eps6: float | None
    t_f: float
    t_after: np.ndarray
    deviation: np.ndarray
    amplitude_rad: float

    def to_dict(self) -> dict:
        return {"label": self.label, "kind": self.kind, "eps6": self.eps6, "t_f_s": self.t_f,
                "t_after_s": self.t_after.tolist(), "deviation_rad": self.deviation.tolist(),
                "amplitude_rad": self.amplitude_rad}


def residual_time_series(params=None, *, optimum: tuple[float, float] | None = None,
                         move=CASE3_MOVE, duration: float = 10.0, n_points: int = 1001,
                         cubic_t_f: float | None = None) -> list[ResidualSeries]:
    """Figs. 8b/8c data: ``η(t) − ηf`` for ``t_f <= t <= t_f + duration`` (closed form).

    Curves: the optimum ``optimum = (ε6, t_f)`` (default: the first zero of the quintic,
    ε6 = 0), the paper's optimum, the Table 2 points, and the cubic at ``cubic_t_f``
    (default: the optimum's t_f).
    """
    p = _params(params)
    duration = check_positive("duration", duration, unit="s")
    n_points = check_int("n_points", n_points, minimum=2)
    if optimum is None:
        optimum = (0.0, float(quintic_zero_times(p.omega, 5.0)[0]))
    tau = np.linspace(0.0, duration, n_points)
    specs = [("HOTP optimum (this work)", "hotp", optimum[0], optimum[1]),
             ("HOTP paper optimum", "hotp", *PAPER_OPTIMUM)]
    specs += [(f"Table 2: t_f = {tf:g} s, eps6 = {e6:g}", "hotp", e6, tf)
              for tf, e6 in TABLE2_POINTS]
    ctf = optimum[1] if cubic_t_f is None else check_positive("cubic_t_f", cubic_t_f, unit="s")
    specs.append((f"cubic spline [10], t_f = {ctf:g} s", "cubic", None, ctf))
    out = []
    for label, kind, e6, tf in specs:
        traj = HOTP(e6, tf, *move) if kind == "hotp" else Cubic(tf, *move)
        dev = residual_response(traj, p, tf + tau)
        out.append(ResidualSeries(label=label, kind=kind, eps6=e6, t_f=float(tf), t_after=tau,
                                  deviation=dev, amplitude_rad=residual_vibration(traj, p).rad))
    return out


@dataclass(frozen=True)
class Section41Results:
    """All section 4.1 data (see the module docstring)."""

    params: JointParams
    case1: list[TrajectoryCurve]
    case2: list[TrajectoryCurve]
    case3: list[TrajectoryCurve]
    table2: list[Table2Row]
    optimum: HOTPOptimum
    quintic_zero_times: np.ndarray
    paper_optimum_residual: float
    eq58_residual: float
    residual_series: list[ResidualSeries]
    extra: dict = field(default_factory=dict)

    def iterations_to(self, threshold: float) -> int | None:
        """First PSO iteration whose best residual is <= ``threshold`` (0 = initial swarm)."""
        hit = np.flatnonzero(self.optimum.history <= threshold)
        return int(hit[0]) if hit.size else None

    def to_dict(self) -> dict:
        return {
            "params": self.params.to_dict(),
            "case1": [c.to_dict() for c in self.case1],
            "case2": [c.to_dict() for c in self.case2],
            "case3": [c.to_dict() for c in self.case3],
            "table2": [r.to_dict() for r in self.table2],
            "optimum": self.optimum.to_dict(),
            "quintic_zero_times_s": self.quintic_zero_times.tolist(),
            "paper_optimum": {"eps6": PAPER_OPTIMUM[0], "tf_s": PAPER_OPTIMUM[1],
                              "residual_amplitude_normalized": self.paper_optimum_residual},
            "eq58": {"eps6": EQ58_EPS6, "tf_s": PAPER_OPTIMUM[1],
                     "residual_amplitude_normalized": self.eq58_residual},
            "iterations_to_1e-3": self.iterations_to(1e-3),
            "iterations_to_1e-6": self.iterations_to(1e-6),
            "residual_series": [s.to_dict() for s in self.residual_series],
            **self.extra,
        }


def run_section41(params=None, *, rng=0, n_particles: int = 50, iterations: int = 100,
                  n_points: int = 301, series_duration: float = 10.0,
                  series_points: int = 1001) -> Section41Results:
    """Compute every section 4.1 result (Cases 1-3, Table 2, PSO optimum, Fig. 8 series).

    ``rng`` seeds the PSO (recorded in ``optimum.pso.seed``). Takes well under a second.
    """
    p = _params(params)
    opt = optimize_hotp(p, n_particles=n_particles, iterations=iterations, rng=rng)
    zeros = quintic_zero_times(p.omega, 5.0)
    paper = residual_vibration(HOTP(PAPER_OPTIMUM[0], PAPER_OPTIMUM[1]), p).normalized
    eq58 = residual_vibration(HOTP(EQ58_EPS6, PAPER_OPTIMUM[1]), p).normalized
    return Section41Results(
        params=p,
        case1=case1_trajectories(n_points=n_points),
        case2=case2_trajectories(n_points=n_points),
        case3=case3_trajectories(n_points=n_points),
        table2=table2(p),
        optimum=opt,
        quintic_zero_times=zeros,
        paper_optimum_residual=paper,
        eq58_residual=eq58,
        residual_series=residual_time_series(p, optimum=(opt.eps6, opt.t_f),
                                             duration=series_duration, n_points=series_points),
    )
