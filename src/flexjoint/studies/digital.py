"""The "what does it take" study (issue 27, item 3): the §4.2 loop on a real drive.

Grid: sample rate × computation delay × encoder resolution × sensing × friction, the
fixed-time NTSMC of §4.2 (T_s = 1 s) on the paper's single joint tracking the optimal HOTP
5° → 45°, plant at rest at 0 rad. Each grid point is one run of :func:`flexjoint.simulate`
(the ``"digital"`` backend, batched per sample rate and chunked); the reference is the
continuous loop (``sample_time = 0``, ideal measurements, no friction), and each rate's ideal
digital loop (no delay, exact sensors, no friction) is run alongside.

Metrics per run: ``simulate(..., reduce=Reduce(tol=1e-3, t_f=t_f))``, the one definition
of :mod:`flexjoint.simulation.reduce` (the driver reduces the digital backend's histories):
``convergence_time_s`` (|e1| < 1e-3 rad from then on), ``residual_rad`` (residual vibration
amplitude of E = q − θ over t >= t_f), ``peak_torque_Nm`` (peak applied torque),
``chattering_Nm`` (RMS of the applied torque's sample-to-sample increments after t_f),
``max_error_rad``, ``iae_rad_s``; an arm's: the worst joint's (the IAE summed), and
``diverged`` (status != 0). A run *passes* when it did not diverge and its convergence time,
residual vibration and peak torque are each within ``tolerance`` (10 %) of the continuous
loop's (the chattering is reported, not judged: the continuous loop's is that of a smooth
torque, every sampled law adds jumps by construction).

The one-line answer per (sensing, friction, delay): the smallest rate N and encoder width B
such that *every* tested combination with rate >= N and bits >= B passes (a Pareto set when
there are several), or "no tested combination".

Encoders: ``bits`` on both the motor and the link angle (the link one unused with the
observer), rate by backward difference of the quantised motor angle (full sensing) or the
observer's estimate (motor + observer: the default :class:`~flexjoint.control.observer.
NonlinearObserver`, poles −10·ω·(1, 1.15, 1.3, 1.45)).
Friction "on": :data:`STUDY_FRICTION`, unknown to the controller.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flexjoint.control.interface import DigitalInterface, counts_of_bits
from flexjoint.control.observer import NonlinearObserver
from flexjoint.errors import InvalidParameterError
from flexjoint.models.friction import JointFriction, with_friction
from flexjoint.models.params import JointParams
from flexjoint.simulation.reduce import METRICS, Reduce

__all__ = ["DigitalStudy", "run_digital_study", "run_planar2_study", "STUDY_FRICTION",
           "DEFAULT_GRID", "PLANAR2_MOVE", "planar2_friction", "answer_lines"]

#: the motor friction of "friction on" (b, F_c, F_s, v_s, v_t): Coulomb 2 N·m (20 % of the
#: gravity torque Mgl), breakaway 3 N·m, viscous 0.5 N·m·s/rad
STUDY_FRICTION = JointFriction(viscous=0.5, coulomb=2.0, static=3.0, stribeck_velocity=0.05,
                               smoothing_velocity=0.005)

#: the issue's grid
DEFAULT_GRID = {
    "rate_hz": (500.0, 1000.0, 2000.0, 5000.0, 10000.0),
    "delay": (0, 1, 2),
    "bits": (12, 14, 17, 20),
    "sensing": ("full", "motor+observer"),
    "friction": ("off", "on"),
}
#: the judged metrics (names of :data:`flexjoint.simulation.reduce.METRICS`)
_METRICS = ("convergence_time_s", "residual_rad", "peak_torque_Nm")
#: what every row records: the metrics of ``simulate(..., reduce=...)``, one definition
ROW_METRICS = METRICS
_CHUNK = 12


def _reduce_spec(t_f: float, tol: float) -> Reduce:
    return Reduce(metrics=METRICS, tol=tol, t_f=t_f)


def _row_metrics(res, i: int | None = None) -> dict[str, Any]:
    """The reduced run ``i`` of ``res`` (one run: ``i=None``) as a row: the metrics of
    :mod:`flexjoint.simulation.reduce` (nan where the run failed; the convergence time nan
    where |e1| never settles) and ``diverged`` (status != 0)."""
    status = np.asarray(res.status)
    st = int(status if i is None else status.reshape(-1)[i])
    out: dict[str, Any] = {"diverged": st != 0}
    for k in ROW_METRICS:
        v = np.asarray(res.metrics[k], dtype=float)
        out[k] = float(v if i is None else v.reshape(-1)[i])
    return out


#: absolute floors of the acceptance band (a metric near 0 in the continuous loop, e.g. the
#: residual vibration of a vibration-free plan, is judged to this instead of 10 % of ~0)
ABS_FLOOR = {"convergence_time_s": 0.01, "residual_rad": 1e-4, "peak_torque_Nm": 0.0}


def _close(v, ref, tol, floor: float = 0.0) -> bool:
    """Within the band (nan, a convergence time that never settles, passes only against
    nan)."""
    if not (math.isfinite(v) and math.isfinite(ref)):
        return math.isnan(v) and math.isnan(ref)
    return abs(v - ref) <= max(tol * abs(ref), floor)


@dataclass(frozen=True, eq=False)
class DigitalStudy:
    """The rows of the grid, the continuous and ideal-digital references, the settings."""

    rows: tuple[dict[str, Any], ...]
    continuous: dict[str, Any]
    ideal: dict[float, dict[str, Any]]
    settings: dict[str, Any] = field(default_factory=dict)

    def find(self, **key) -> dict[str, Any]:
        for r in self.rows:
            if all(r[k] == v for k, v in key.items()):
                return r
        raise InvalidParameterError(f"no study row with {key}")

    def answers(self) -> list[str]:
        return answer_lines(self)

    def to_dict(self) -> dict[str, Any]:
        return {"settings": self.settings, "continuous": self.continuous,
                "ideal_digital": {f"{k:g}": v for k, v in self.ideal.items()},
                "rows": list(self.rows), "answers": self.answers()}


def _pareto(passes: dict[tuple[float, int], bool], rates, bits) -> list[tuple[float, int]]:
    """Minimal (N, B) with every (rate >= N, bits >= B) passing."""
    good = []
    for n in rates:
        for b in bits:
            if all(passes[(r, c)] for r in rates if r >= n for c in bits if c >= b):
                good.append((n, b))
    return [(n, b) for n, b in good
            if not any((n2 <= n and b2 <= b) and (n2, b2) != (n, b) for n2, b2 in good)]


def answer_lines(study: DigitalStudy) -> list[str]:
    """The one-line answer per (sensing, friction, delay)."""
    s = study.settings
    rates, bits = list(s["rate_hz"]), list(s["bits"])
    tol = s["tolerance"]
    out = []
    for sensing in s["sensing"]:
        for fr in s["friction"]:
            for d in s["delay"]:
                passes = {(r["rate_hz"], r["bits"]): r["passes"] for r in study.rows
                          if r["sensing"] == sensing and r["friction"] == fr
                          and r["delay"] == d}
                front = _pareto(passes, rates, bits)
                head = (f"{s['scenario']}, {sensing} sensing, friction {fr}, "
                        f"{d}-sample delay: ")
                if not front:
                    ok = sorted(k for k, v in passes.items() if v)
                    tail = ("no tested combination stays within "
                            f"{tol:.0%} of the continuous metrics"
                            + (" for every higher rate and resolution (passing alone: "
                               + ", ".join(f"{r / 1e3:g} kHz/{b} bit" for r, b in ok) + ")"
                               if ok else ""))
                else:
                    tail = ("the fixed-time law needs " + " or ".join(
                        f">= {n / 1e3:g} kHz"
                        + (" (the lowest rate tested)" if n == min(rates) else "")
                        + f" with >= {b}-bit encoders"
                        + (" (the coarsest tested)" if b == min(bits) else "")
                        for n, b in front)
                        + f" to stay within {tol:.0%} of the continuous metrics")
                out.append(head + tail)
    return out


def _grid(grid, duration):
    g = dict(DEFAULT_GRID)
    if grid:
        unknown = set(grid) - set(g)
        if unknown:
            raise InvalidParameterError(f"unknown study axis {sorted(unknown)}; axes are "
                                        f"{', '.join(g)}")
        g.update({k: tuple(v) for k, v in grid.items()})
    for r in g["rate_hz"]:
        if not (isinstance(r, (int, float)) and math.isfinite(r) and r > 0):
            raise InvalidParameterError(f"sample rate {r!r} Hz must be > 0")
        if 1.0 / r > duration:
            raise InvalidParameterError(
                f"sample rate {r:g} Hz: its period {1.0 / r:g} s is longer than the move "
                f"({duration:g} s); choose a rate >= {1.0 / duration:g} Hz")
    for b in g["bits"]:
        counts_of_bits(b)
    for d in g["delay"]:
        DigitalInterface(delay_samples=d)
    return g


#: the planar2 move: (0°, 0°) -> (60°, −30°) in 1.5 s (the flat9 plan of the arm study),
#: exact motor reference, 4 s, the arm at rest on the plan's start (a vibration-free move: the
#: continuous loop's residual vibration is ~0, judged against ABS_FLOOR)
PLANAR2_MOVE = {"start_deg": (0.0, 0.0), "goal_deg": (60.0, -30.0), "t_f": 1.5,
                "plan": "flat9", "x0_offset_deg": (0.0, 0.0)}


#: the planar2 observer's pole scale: poles −3·ω·(1 … 1.6), ω ≈ 105 rad/s the arm's fastest
#: mode (10, the single joint's default, amplifies the encoder steps too much here)
PLANAR2_OBSERVER_SCALE = 3.0


def planar2_friction(arm, friction: JointFriction = STUDY_FRICTION) -> tuple:
    """Per joint: ``friction`` scaled by B_j/J_m of the paper's joint (10 kg·m²), i.e. the
    same deceleration per unit motor inertia as the single joint's "friction on"."""
    out = []
    for b in np.asarray(arm.B, dtype=float):
        f = b / 10.0
        out.append(JointFriction(viscous=friction.viscous * f, coulomb=friction.coulomb * f,
                                 static=friction.static * f,
                                 stribeck_velocity=friction.stribeck_velocity,
                                 smoothing_velocity=friction.smoothing_velocity))
    return tuple(out)


def run_planar2_study(*, grid: dict | None = None, duration: float = 4.0,
                      tol_rad: float = 1e-3, tolerance: float = 0.10,
                      friction: JointFriction = STUDY_FRICTION, observer=None,
                      progress=None) -> DigitalStudy:
    """The planar2 move (:data:`PLANAR2_MOVE`) with the fixed-time NTSMC (ξ = ARM_XI) per
    joint over the grid (motor + observer: ``observer``, default the arm's
    NonlinearObserver with :data:`PLANAR2_OBSERVER_SCALE`); one :func:`flexjoint.simulate`
    call per run (the arm path is not batched)."""
    import warnings

    from flexjoint.control.fixed_time import ARM_XI, FixedTimeNTSMC
    from flexjoint.errors import DoubtfulSettingWarning
    from flexjoint.models.arm import ElasticJointArm
    from flexjoint.simulation.driver import simulate
    from flexjoint.trajectories.arm_feedforward import ArmMotorReference
    from flexjoint.trajectories.joint_space import joint_plan

    g = _grid(grid, duration)
    obs = NonlinearObserver(scale=PLANAR2_OBSERVER_SCALE) if observer is None else observer
    arm = ElasticJointArm.from_robot("planar2")
    mv = PLANAR2_MOVE
    start, goal = np.radians(mv["start_deg"]), np.radians(mv["goal_deg"])
    plan = joint_plan(mv["plan"], start, goal, mv["t_f"])
    ref = ArmMotorReference(arm, plan, "exact")
    x0 = arm.rest_state(start + np.radians(mv["x0_offset_deg"]))   # at rest on the plan
    fr_joints = planar2_friction(arm, friction)
    arm_f = with_friction(arm, fr_joints)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        law = FixedTimeNTSMC(xi=ARM_XI)
    t_start = time.perf_counter()
    span = (0.0, duration)
    red = _reduce_spec(mv["t_f"], tol_rad)
    cont = simulate(arm, law.with_sample_time(0.0), ref, span, model=arm, x0=x0, reduce=red)
    cm = _row_metrics(cont)
    rows: list[dict[str, Any]] = []
    ideal: dict[float, dict[str, Any]] = {}
    for rate in g["rate_hz"]:
        base = law.with_sample_time(1.0 / rate)
        r = simulate(arm, base.with_interface(DigitalInterface()), ref, span, model=arm,
                     x0=x0, solver="digital", on_failure="flag", reduce=red)
        ideal[rate] = _row_metrics(r)
        for d, b, sensing, fr in itertools.product(g["delay"], g["bits"], g["sensing"],
                                                   g["friction"]):
            c = base.with_interface(DigitalInterface.encoders(
                b, delay_samples=d, sensing=sensing,
                observer=obs if sensing == "motor+observer" else None))
            res = simulate(arm_f if fr == "on" else arm, c, ref, span, model=arm, x0=x0,
                           on_failure="flag", reduce=red)
            m = _row_metrics(res)
            ok = (not m["diverged"]) and all(_close(m[k], cm[k], tolerance, ABS_FLOOR[k])
                                                for k in _METRICS)
            rows.append({"rate_hz": rate, "delay": d, "bits": b, "sensing": sensing,
                         "friction": fr, **m, "passes": bool(ok)})
        if progress is not None:
            progress(rate, time.perf_counter() - t_start)
    settings = {"scenario": (f"planar2 fixed-time (ξ = {ARM_XI:g}), {mv['plan']} "
                             f"{tuple(mv['start_deg'])}° -> {tuple(mv['goal_deg'])}° in "
                             f"{mv['t_f']:g} s, exact motor reference"),
                "rate_hz": list(g["rate_hz"]), "delay": list(g["delay"]),
                "bits": list(g["bits"]), "sensing": list(g["sensing"]),
                "friction": list(g["friction"]), "duration_s": duration,
                "tol_rad": tol_rad, "tolerance": tolerance, "t_f_s": mv["t_f"],
                "abs_floor": ABS_FLOOR,
                "friction_on": [f.to_dict() for f in fr_joints], "observer": obs.to_dict(),
                "controller": law.to_dict(), "move": {k: list(v) if isinstance(v, tuple)
                                                      else v for k, v in mv.items()},
                "velocity": "backward difference of the quantised angles (motor and link)",
                "continuous_integrator": cont.metadata["integrator"],
                "metrics": "simulation.reduce (simulate(..., reduce=...)): the worst joint's "
                           "value, the IAE summed over joints",
                "wall_time_s": time.perf_counter() - t_start}
    return DigitalStudy(tuple(rows), cm, ideal, settings)


def run_digital_study(*, grid: dict | None = None, params: JointParams | None = None,
                      duration: float = 5.0, eta0_deg: float = 5.0, etaf_deg: float = 45.0,
                      tol_rad: float = 1e-3, tolerance: float = 0.10,
                      friction: JointFriction = STUDY_FRICTION, observer=None,
                      n_threads: int | None = None, progress=None) -> DigitalStudy:
    """Run the grid (module docstring). ``grid`` overrides keys of :data:`DEFAULT_GRID`."""
    import warnings

    from flexjoint.control.fixed_time import FixedTimeNTSMC
    from flexjoint.errors import DoubtfulSettingWarning
    from flexjoint.simulation.driver import simulate
    from flexjoint.trajectories.polynomial import HOTP

    g = _grid(grid, duration)
    params = JointParams.paper() if params is None else params
    plant_f = with_friction(params, friction)
    # the optimal HOTP of eq. 58 and the §4.2 gains (the paper's own ξ = 0.55 warns)
    ref = HOTP(4.2146e-3, 2.928, math.radians(eta0_deg), math.radians(etaf_deg))
    t_f = ref.t_f
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        law = FixedTimeNTSMC(T_s=1.0)
    obs = NonlinearObserver() if observer is None else observer
    t_start = time.perf_counter()
    red = _reduce_spec(t_f, tol_rad)
    cont = simulate(params, law.with_sample_time(0.0), ref, (0.0, duration), reduce=red)
    cm = _row_metrics(cont)
    combos = list(itertools.product(g["delay"], g["bits"], g["sensing"], g["friction"]))
    rows: list[dict[str, Any]] = []
    ideal: dict[float, dict[str, Any]] = {}
    opts = {} if n_threads is None else {"n_threads": n_threads}
    for rate in g["rate_hz"]:
        T = 1.0 / rate
        base = law.with_sample_time(T)
        runs = [(None, "off", base.with_interface(DigitalInterface()))]
        for d, b, sensing, fr in combos:
            iface = DigitalInterface.encoders(
                b, delay_samples=d, sensing=sensing,
                observer=obs if sensing == "motor+observer" else None)
            runs.append(((d, b, sensing, fr), fr, base.with_interface(iface)))
        for lo in range(0, len(runs), _CHUNK):
            chunk = runs[lo:lo + _CHUNK]
            plants = [plant_f if fr == "on" else params for _k, fr, _c in chunk]
            ctrls = [c for _k, _fr, c in chunk]
            res = simulate(plants, ctrls, ref, (0.0, duration), model=params,
                           on_failure="flag", options=opts, reduce=red)
            for i, (key, _fr, _c) in enumerate(chunk):
                m = _row_metrics(res, i)
                if key is None:
                    ideal[rate] = m
                    continue
                d, b, sensing, fr = key
                ok = (not m["diverged"]) and all(_close(m[k], cm[k], tolerance, ABS_FLOOR[k])
                                                 for k in _METRICS)
                rows.append({"rate_hz": rate, "delay": d, "bits": b, "sensing": sensing,
                             "friction": fr, **m, "passes": bool(ok)})
            del res
        if progress is not None:
            progress(rate, time.perf_counter() - t_start)
    settings = {"scenario": f"§4.2 fixed-time (T_s = 1 s), HOTP {eta0_deg:g}° -> "
                            f"{etaf_deg:g}°, single joint",
                "rate_hz": list(g["rate_hz"]), "delay": list(g["delay"]),
                "bits": list(g["bits"]), "sensing": list(g["sensing"]),
                "friction": list(g["friction"]), "duration_s": duration,
                "tol_rad": tol_rad, "tolerance": tolerance, "t_f_s": t_f,
                "abs_floor": ABS_FLOOR,
                "friction_on": friction.to_dict(), "observer": obs.to_dict(),
                "plant": params.to_dict(), "controller": law.to_dict(),
                "velocity": "backward difference of the quantised motor angle (full sensing)",
                "continuous_integrator": cont.metadata["integrator"],
                "metrics": "simulation.reduce (simulate(..., reduce=...))",
                "wall_time_s": time.perf_counter() - t_start}
    return DigitalStudy(tuple(rows), cm, ideal, settings)
