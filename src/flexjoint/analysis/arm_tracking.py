"""One closed-loop tracking run of an elastic-joint arm and its metrics (``flexjoint arm track``).

:func:`track_arm` is what ``flexjoint arm track`` computes, as a library call: the arm (the true
plant, maybe torque-limited) tracks a rest-to-rest joint-space plan from ``start`` to ``goal``
with a per-joint law on the motor side; the motor reference is the plan's exact flatness
feed-forward, its static eq. 18 correction or the plan itself. The metrics are the command's:
convergence time of every joint's motor error, residual vibration of the links after ``t_f``
(half the peak-to-peak of ``q − goal``, the largest joint), peak motor torque per joint
(after saturation), whether a limit saturated. ``flexjoint sweep --command arm-track`` calls it
once per run.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

from flexjoint.errors import DoubtfulSettingWarning, InvalidParameterError, check_array

__all__ = ["ARM_PLANS", "ARM_FEEDFORWARD", "ARM_CONTROLLERS", "ARM_X0", "arm_tracking_run",
           "track_arm"]

#: plan families of :func:`flexjoint.trajectories.joint_space.joint_plan`
ARM_PLANS = ("flat9", "quintic", "hotp", "cubic")
#: motor references: exact flatness feed-forward, eq. 18 static correction, the plan itself
ARM_FEEDFORWARD = ("exact", "static", "none")
#: per-joint laws on the motor side
ARM_CONTROLLERS = ("fixed-time", "finite-time", "pd-gravity", "pd-feedforward")
#: initial-condition readings
ARM_X0 = ("on_reference", "rest_at_zero")


def _choice(name: str, value: str, options: tuple[str, ...]) -> str:
    if value not in options:
        raise InvalidParameterError(
            f"{name} must be one of {', '.join(map(repr, options))}, got {value!r}")
    return value


def arm_tracking_run(arm, start, goal, *, tf: float, plan: str = "flat9",
                     feedforward: str = "exact", controller: str = "pd-feedforward",
                     duration: float, x0: str = "on_reference", dt: float | None = None,
                     model=None, sample_time: float = 5e-4) -> tuple[Any, Any, dict[str, Any]]:
    """The run of :func:`track_arm`: ``(controller, reference, simulate keywords)``.

    ``arm`` tracks the plan ``plan`` from ``start`` to ``goal`` (link angles [rad], arrays of
    ``arm.n_joints``) in ``tf`` s; the arguments as :func:`track_arm`'s (checked there). The
    keywords hold ``t_span=(0, duration)``, the model, initial condition, feed-forward,
    ``dt``, ``rtol = atol = 1e-9`` and ``on_failure="flag"``: ``simulate(arm, controller,
    reference, **kw)`` is the run (``flexjoint sweep --command arm-track`` adds ``reduce=``).
    Raises :class:`InvalidParameterError` for a model of another arm, or the exact
    feed-forward on a damped model.
    """
    from flexjoint.control import FiniteTimeNTSMC, FixedTimeNTSMC
    from flexjoint.control.fixed_time import ARM_XI
    from flexjoint.control.pd_feedforward import MotorPDFeedforward
    from flexjoint.control.pd_gravity import PDGravity
    from flexjoint.trajectories.arm_feedforward import ArmMotorReference
    from flexjoint.trajectories.joint_space import joint_plan

    n = arm.n_joints
    model = (arm if model is None else model).replace(torque_limit=np.inf)   # no saturation
    if model.n_joints != n:
        raise InvalidParameterError(
            f"model has {model.n_joints} joints but the arm has {n}; give a model of the same "
            "arm")
    path = joint_plan(plan, start, goal, tf)
    if feedforward == "exact" and np.any(model.D != 0):
        raise InvalidParameterError(
            "feedforward='exact' needs zero joint damping (with damping the deflection "
            "follows a filter); use feedforward='static'")
    if feedforward == "exact" or controller == "pd-feedforward":
        # the motor reference of the model (and, for pd-feedforward, its torque τ_ff(t))
        reference, sim_ff = ArmMotorReference(model, path, feedforward), "none"
    else:
        reference, sim_ff = path, feedforward
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        if controller == "fixed-time":
            ctrl = FixedTimeNTSMC(xi=ARM_XI)
        elif controller == "finite-time":
            ctrl = FiniteTimeNTSMC()
        elif controller == "pd-gravity":
            ctrl = PDGravity.for_arm(model, goal)
        else:
            ctrl = MotorPDFeedforward.for_arm(model, reference)
    ctrl = ctrl.with_sample_time(sample_time)
    if dt is None:
        dt = 1e-4 if controller == "finite-time" else 1e-3
    kw = dict(t_span=(0.0, float(duration)), model=model, initial_condition=x0,
              feedforward=sim_ff, dt=dt, rtol=1e-9, atol=1e-9, on_failure="flag")
    return ctrl, reference, kw


def track_arm(arm, goal, *, start=None, tf: float = 1.5, plan: str = "flat9",
              feedforward: str = "exact", controller: str = "pd-feedforward",
              duration: float | None = None, x0: str = "on_reference",
              dt: float | None = None, tol: float = 1e-3,
              model=None, sample_time: float = 5e-4) -> tuple[Any, dict[str, Any]]:
    """Simulate ``arm`` tracking a rest-to-rest move; returns ``(result, metrics)``.

    Parameters
    ----------
    arm : ElasticJointArm
        The true plant (its ``torque_limit`` saturates the applied torque).
    goal, start : array_like (n,)
        Goal and start link angles [rad] (start default: all 0).
    tf : float
        Plan duration [s].
    plan : {"flat9", "quintic", "hotp", "cubic"}
        Plan family per joint.
    feedforward : {"exact", "static", "none"}
        Motor reference: ``q_d + K⁻¹(M q̈_d + c + g)`` (needs zero joint damping), ``q_d +
        K⁻¹ g(q_d)``, or ``q_d``.
    controller : {"fixed-time", "finite-time", "pd-gravity", "pd-feedforward"}
        Per-joint law (fixed-time NTSMC with ξ = ``ARM_XI`` = 0.35, finite-time NTSMC, PD + gravity
        compensation at the goal, collocated motor PD + the reference's nominal feed-forward
        torque :class:`~flexjoint.control.pd_feedforward.MotorPDFeedforward`).
    duration : float, optional
        Simulated time [s], > ``tf`` (default ``tf + 1.5``).
    x0 : {"on_reference", "rest_at_zero"}
        Initial condition reading.
    dt : float, optional
        Output spacing / fixed step [s] (default 1e-4 for the finite-time law, else 1e-3).
    tol : float
        Convergence threshold on |e1| [rad].
    model : ElasticJointArm, optional
        What the controller (and the exact feed-forward) believes; default: ``arm`` itself.
        Its torque limit is ignored (the law is not saturation-aware).
    sample_time : float
        Sample time of the digital controller [s] (zero-order hold; default 5e-4 s = 2 kHz;
        0 = the continuous loop).

    Returns
    -------
    result : SimulationResult
    metrics : dict
        ``convergence_time_s`` (per joint, None if never), ``residual_vibration_rad``,
        ``peak_motor_torque_Nm`` (per joint, up to a runaway), ``saturated``, ``solver``,
        ``success``, ``status`` ("success", "diverged", ...), ``diverged``, ``message`` (names
        the joint, time and bound of a runaway) and ``fallback`` (None, or the integrator
        fallback of ``solver="auto"``). A run that did not succeed has no residual
        (``residual_vibration_rad`` None) and no convergence times.
    """
    from flexjoint.analysis.metrics import convergence_time
    from flexjoint.simulation import simulate
    from flexjoint.simulation.result import Status

    n = arm.n_joints
    goal = check_array("goal", goal, ndim=1)
    start = np.zeros(n) if start is None else check_array("start", start, ndim=1)
    for name, v in (("goal", goal), ("start", start)):
        if v.size != n:
            raise InvalidParameterError(
                f"{name} has {v.size} angles, expected {n} (one per joint of {arm.name})")
    _choice("plan", plan, ARM_PLANS)
    _choice("feedforward", feedforward, ARM_FEEDFORWARD)
    _choice("controller", controller, ARM_CONTROLLERS)
    _choice("x0", x0, ARM_X0)
    if not (isinstance(tf, (int, float)) and math.isfinite(tf) and tf > 0):
        raise InvalidParameterError(f"tf must be a finite number > 0 s, got {tf!r}")
    duration = float(tf) + 1.5 if duration is None else float(duration)
    if not duration > tf:
        raise InvalidParameterError(
            f"duration must be > tf (the residual vibration is measured after t_f), got "
            f"{duration!r} s <= {tf!r} s")
    ctrl, reference, kw = arm_tracking_run(
        arm, start, goal, tf=tf, plan=plan, feedforward=feedforward, controller=controller,
        duration=duration, x0=x0, dt=dt, model=model, sample_time=sample_time)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        res = simulate(arm, ctrl, reference, **kw)
    t = res.t
    q = res.x[:, :n]
    tau_req = res.per_joint("tau")
    tau = arm.clip_torque(tau_req)
    e1 = res.per_joint("e1")
    ok = bool(res.success)
    conv = []
    for j in range(n if ok else 0):
        c = convergence_time(t, e1[:, j], tol)
        conv.append(None if c is None or not np.isfinite(c) else float(c))
    dev = q[t >= tf] - goal
    with np.errstate(invalid="ignore"):
        peak = np.nanmax(np.abs(tau), axis=0)
    metrics = {
        "convergence_time_s": conv if ok else [None] * n,
        # a run that diverged has no residual (its states are NaN from the runaway on)
        "residual_vibration_rad": (float(np.max(0.5 * (dev.max(axis=0) - dev.min(axis=0))))
                                   if ok else None),
        "peak_motor_torque_Nm": [float(v) for v in peak],
        "saturated": bool(np.any(arm.saturated(np.nan_to_num(tau_req)))),
        "solver": res.metadata.get("integrator"),
        "sample_time_s": res.metadata["sample_time_s"],
        "success": ok,
        "status": Status(int(np.asarray(res.status))).name.lower(),
        "diverged": bool(np.any(res.diverged)),
        "message": res.message,
        "fallback": res.fallback,
    }
    return res, metrics

