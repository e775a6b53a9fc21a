"""The multi-link arm study of the report (issue 11): planar2, controllers × references × limits.

Data only (no I/O): :func:`arm_study` runs the planar2 arm through :func:`flexjoint.simulate`
(the compiled ``arm-compiled``/``arm-compiled-rk4`` backends) for the fixed-time and
finite-time NTSMC per joint and the PD + gravity baseline (Tomei 1991), the exact (flatness)
references, with and without a torque limit,
and returns metrics and time histories (joint angles, link deflections θ − q, torques).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from flexjoint.errors import DoubtfulSettingWarning

__all__ = ["ArmStudyConfig", "arm_study", "arm_track_metrics", "arms_summary"]


@dataclass(frozen=True)
class ArmStudyConfig:
    """Settings of the planar2 study (angles in degrees, SI otherwise)."""

    start_deg: tuple[float, float] = (0.0, 0.0)
    goal_deg: tuple[float, float] = (60.0, -30.0)
    t_f: float = 1.5
    duration: float = 4.0
    plan: str = "flat9"
    #: offset of the initial link angles from the plan start (plant at rest there) [deg]
    x0_offset_deg: tuple[float, float] = (0.0, 0.0)
    #: the limited case clips every joint to this fraction of the unlimited run's peak torque
    limit_fraction: float = 0.8
    n_out: int = 801


def arm_track_metrics(t, y, aux, n: int, goal, t_f: float, *, tol: float = 1e-3,
                      torque_limit=None) -> dict[str, Any]:
    """Metrics of one arm run (kernel layout: ``y`` (m, 5n), ``aux`` (m, 4n)).

    ``convergence_time_s`` per joint (first time after which |e1| < tol; None if never),
    ``residual_vibration_rad`` (max over joints of half the peak-to-peak of q_i − goal_i for
    t >= t_f), ``peak_motor_torque_Nm`` per joint (after saturation), ``saturated``.
    """
    from flexjoint.analysis.metrics import convergence_time

    q = y[:, :n]
    e1 = aux[:, 2 * n:3 * n]
    tau = aux[:, :n]
    if torque_limit is not None:
        lim = np.asarray(torque_limit, dtype=float)
        saturated = bool(np.any(np.abs(tau) > lim))
        tau = np.clip(tau, -lim, lim)
    else:
        saturated = False
    conv = []
    for j in range(n):
        c = convergence_time(t, e1[:, j], tol)
        conv.append(None if c is None or not math.isfinite(c) else float(c))
    after = t >= t_f
    dev = q[after] - np.asarray(goal)
    resid = float(np.max(0.5 * (dev.max(axis=0) - dev.min(axis=0)))) if np.any(after) else None
    return {
        "convergence_time_s": conv,
        "residual_vibration_rad": resid,
        "peak_motor_torque_Nm": [float(v) for v in np.abs(tau).max(axis=0)],
        "saturated": saturated,
        "max_link_tracking_error_rad": None,
    }


def arm_study(config: ArmStudyConfig | None = None) -> dict[str, Any]:
    """Run the planar2 cases; returns ``{"config", "cases": [...], "series": {...}}``."""
    from flexjoint.control import FiniteTimeNTSMC, FixedTimeNTSMC
    from flexjoint.control.fixed_time import ARM_XI
    from flexjoint.control.pd_gravity import PDGravity
    from flexjoint.models.arm import ElasticJointArm
    from flexjoint.simulation import simulate
    from flexjoint.trajectories.arm_feedforward import ArmMotorReference
    from flexjoint.trajectories.joint_space import joint_plan

    cfg = config or ArmStudyConfig()
    arm = ElasticJointArm.from_robot("planar2")
    n = 2
    start = np.radians(cfg.start_deg)
    goal = np.radians(cfg.goal_deg)
    plan = joint_plan(cfg.plan, start, goal, cfg.t_f)
    x0 = arm.rest_state(start + np.radians(cfg.x0_offset_deg))
    t_out = np.linspace(0.0, cfg.duration, cfg.n_out)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        controllers = {"fixed-time": FixedTimeNTSMC(xi=ARM_XI), "finite-time": FiniteTimeNTSMC(),
                       "pd-gravity": PDGravity.for_arm(arm, goal)}
    cases = []
    series = {}
    qd = plan.evaluate(t_out, 0)[0]
    peak_free: dict[tuple[str, str], np.ndarray] = {}
    for limited in (False, True):
        for ctrl_name, ctrl in controllers.items():
            for mode in ("exact", "static"):
                if limited:
                    lim = cfg.limit_fraction * peak_free[(ctrl_name, mode)]
                    plant = arm.replace(torque_limit=lim)
                else:
                    lim = None
                    plant = arm
                # simulate runs the 2 kHz digital controller on the compiled arm RK4
                # (zero-order hold between samples)
                ref = (ArmMotorReference(arm, plan, "exact") if mode == "exact" else plan)
                # the integration step: the 2 kHz controller's sample time (5e-4 s), or its
                # fifth for the finite-time law; the output grid is computed from it
                dt = 1e-4 if ctrl_name == "finite-time" else 5e-4
                res = simulate(plant, ctrl, ref, t_span=(0.0, cfg.duration), model=arm,
                                  x0=x0, feedforward="none" if mode == "exact" else mode,
                                  dt=dt, rtol=1e-9, atol=1e-9,
                                  options={"save_every": max(1, round(cfg.duration / dt
                                                                      / (cfg.n_out - 1)))})
                tt = res.t
                y = np.concatenate([res.x, res.z], axis=-1) if res.z.size else res.x
                tau_req = res.per_joint("tau")
                aux = np.concatenate([tau_req, res.per_joint("s"), res.per_joint("e1"),
                                      res.per_joint("e2")], axis=-1)
                r = {"message": res.message, "integrator": res.metadata.get("integrator")}
                m = arm_track_metrics(tt, y, aux, n, goal, cfg.t_f, torque_limit=lim)
                m["max_link_tracking_error_rad"] = float(np.abs(y[:, :n] - plan.evaluate(
                    tt, 0)[0]).max())
                if not limited:
                    peak_free[(ctrl_name, mode)] = np.abs(aux[:, :n]).max(axis=0)
                label = f"{ctrl_name} / {mode}" + (" / limited" if limited else "")
                cases.append({"name": label, "controller": ctrl_name, "reference": mode,
                              "torque_limit_Nm": None if lim is None else [float(v) for v in lim],
                              "status": r["message"], "solver": r["integrator"], **m})
                tau = aux[:, :n] if lim is None else np.clip(aux[:, :n], -lim, lim)
                series[label] = {"t": tt, "q": y[:, :n], "deflection": y[:, 2 * n:3 * n]
                                 - y[:, :n], "tau": tau, "e1": aux[:, 2 * n:3 * n]}
    return {"config": asdict(cfg), "cases": cases, "series": series,
            "plan": {"t": t_out, "q": qd}}


def arms_summary(quick: bool = True) -> dict[str, Any]:
    """JSON-ready summary of :func:`arm_study` for the report (series subsampled).

    ``cases``: the metrics table; ``series``: for the unlimited runs, ``t`` and per joint the
    link angle, deflection and torque on at most 201 points; ``plan``: the plan on the same
    grid. ``quick`` shortens the run (3 s instead of 4 s, coarser output).
    """
    cfg = ArmStudyConfig(duration=3.0, n_out=301) if quick else ArmStudyConfig()
    st = arm_study(cfg)
    step = max(1, (cfg.n_out - 1) // 200)
    series = {}
    for name, s in st["series"].items():
        if name.endswith("limited"):
            continue
        series[name] = {"t": s["t"][::step].tolist(), "q": s["q"][::step].tolist(),
                        "deflection": s["deflection"][::step].tolist(),
                        "tau": s["tau"][::step].tolist()}
    return {"config": st["config"], "cases": st["cases"], "series": series,
            "plan": {"t": st["plan"]["t"][::step].tolist(),
                     "q": st["plan"]["q"][::step].tolist()}}
