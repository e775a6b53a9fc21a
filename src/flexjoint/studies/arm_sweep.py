"""Sweeps of ``flexjoint arm track``: the ``arm-track`` command of :mod:`flexjoint.studies.sweep`.

Every run is the run of :func:`flexjoint.analysis.arm_tracking.track_arm` (the same arm, law,
plan, motor reference and options), simulated by ``flexjoint.simulate(arm, ...,
reduce=Reduce(tol, t_f), on_failure="flag")``: a built-in robot (``arm.robot``), its joint
stiffness scaled by ``arm.stiffness_scale`` and its payload (the last link's mass and inertia)
by ``arm.payload_scale`` (:func:`flexjoint.models.arm.perturbed_arm`), joint damping
``arm.damping`` on every joint; the controller's model is that arm, or with
``model.nominal=true`` the unperturbed robot (so the two scales are a model mismatch, the
robustness question); a rest-to-rest move from ``move.start_deg.J`` to ``move.goal_deg.J``
(joint ``J`` = 1..n, degrees; unset joints stay at 0) in ``move.tf`` seconds with the plan
family ``move.plan``, the motor reference ``controller.feedforward``, the per-joint law
``controller.kind`` sampled every ``controller.sample_time`` (default 5e-4 s, zero-order hold;
0 = continuous). A row holds the metrics of :mod:`flexjoint.simulation.reduce` (each the
largest over the joints; the IAE summed over them) and the run's status, the driver's
integrator fallback and, for a failed run (nan metrics), the driver's message.

Designs, seeding, chunks, resume and executors are the sweep's (:func:`run_sweep` with a
``SweepDesign(command="arm-track")``, ``flexjoint sweep --command arm-track``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from flexjoint.analysis.arm_tracking import (
    ARM_CONTROLLERS,
    ARM_FEEDFORWARD,
    ARM_PLANS,
    ARM_X0,
    arm_tracking_run,
)
from flexjoint.errors import InvalidParameterError
from flexjoint.simulation.reduce import METRICS
from flexjoint.studies.sweep_spec import (
    ROW_STATUS,
    SweepCommand,
    _Opt,
    require_duration_after,
    require_sample_time_within,
    runs_one_by_one,
)

__all__ = ["ARM_TRACK", "ARM_SWEEP_OPTIONS", "ARM_METRIC_COLUMNS", "ARM_ROBOTS", "MAX_JOINTS"]

#: built-in robots a sweep can run (URDF files: ``flexjoint arm track --robot PATH.urdf``)
ARM_ROBOTS = ("planar2", "ur5", "panda")
#: per-joint move options exist for joints 1..MAX_JOINTS (the largest built-in robot)
MAX_JOINTS = 7

ARM_SWEEP_OPTIONS: dict[str, _Opt] = {
    "arm.robot": _Opt("planar2", "choice", ARM_ROBOTS),
    "arm.stiffness_scale": _Opt(1.0, "pos"),
    "arm.payload_scale": _Opt(1.0, "pos"),
    "arm.damping": _Opt(0.0, "nonneg", unit="N·m·s/rad"),
    "model.nominal": _Opt(False, "bool"),
    **{f"move.start_deg.{j}": _Opt(0.0, "real", unit="deg") for j in range(1, MAX_JOINTS + 1)},
    **{f"move.goal_deg.{j}": _Opt(0.0, "real", unit="deg") for j in range(1, MAX_JOINTS + 1)},
    "move.tf": _Opt(1.5, "pos", unit="s"),
    "move.plan": _Opt("flat9", "choice", ARM_PLANS),
    "controller.kind": _Opt("pd-feedforward", "choice", ARM_CONTROLLERS),
    "controller.feedforward": _Opt("exact", "choice", ARM_FEEDFORWARD),
    "controller.sample_time": _Opt(5e-4, "nonneg", unit="s"),
    "simulation.duration": _Opt(3.0, "pos", unit="s"),
    "simulation.initial_condition": _Opt("on_reference", "choice", ARM_X0),
    "simulation.tol": _Opt(1e-3, "pos", unit="rad"),
}
_PER_JOINT = tuple(k for k in ARM_SWEEP_OPTIONS if k.startswith(("move.start_deg.",
                                                                  "move.goal_deg.")))
_ARM_ALIASES = {"simulation.x0": "simulation.initial_condition",
                "move.plan_family": "move.plan"}

#: per-run result columns: the metrics of ``reduce=`` (the largest over the joints; IAE: the
#: sum), then the row's status columns (:data:`flexjoint.studies.sweep_spec.ROW_STATUS`)
ARM_METRIC_COLUMNS = (*METRICS, *ROW_STATUS)


def _joints_of(robot: str) -> int:
    from flexjoint.models.arm import ElasticJointArm

    return ElasticJointArm.from_robot(robot).n_joints


def _check(design) -> None:
    """Every run is valid: joints exist, duration > tf, the move is not empty, exact
    feed-forward only without damping (checked on the design's ranges)."""
    robots = design.choices("arm.robot")
    n_min = min(_joints_of(r) for r in robots)
    for k in _PER_JOINT:
        j = int(k.rsplit(".", 1)[1])
        if j > n_min and (k in design.swept or design.base.get(k, 0.0) != 0.0):
            raise InvalidParameterError(
                f"{k} names joint {j}, but {', '.join(sorted(robots))} has {n_min} joints; "
                f"use move.start_deg.1..{n_min} / move.goal_deg.1..{n_min}")
    require_duration_after(design, "move.tf")
    moving = [k for k in _PER_JOINT if design.value_range(k) != (0.0, 0.0)]
    if not moving:
        raise InvalidParameterError(
            "the move is empty: every start and goal angle is 0; give e.g. --set "
            "move.goal_deg.1=60 --set move.goal_deg.2=-30")
    require_sample_time_within(design)
    _, damp_hi = design.value_range("arm.damping")
    if damp_hi > 0 and "exact" in design.choices("controller.feedforward"):
        raise InvalidParameterError(
            "controller.feedforward=exact needs arm.damping=0 (with joint damping the "
            "deflection follows a filter); use --set controller.feedforward=static")


def _group_key(row: Mapping[str, Any]) -> tuple:
    return (row["arm.robot"], row["arm.stiffness_scale"], row["arm.payload_scale"],
            row["arm.damping"], row["model.nominal"])


def _arm_run(arm, model, row: Mapping[str, Any]):
    """``(arm, controller, reference, simulate keywords)`` of one row: the run ``track_arm``
    makes with the row's options (:func:`~flexjoint.analysis.arm_tracking.arm_tracking_run`),
    reduced (``reduce=Reduce(tol, t_f)``)."""
    from flexjoint.simulation.reduce import Reduce

    n = arm.n_joints
    tf = float(row["move.tf"])
    ctrl, reference, kw = arm_tracking_run(
        arm, np.radians([row[f"move.start_deg.{j}"] for j in range(1, n + 1)]),
        np.radians([row[f"move.goal_deg.{j}"] for j in range(1, n + 1)]), tf=tf,
        plan=row["move.plan"], feedforward=row["controller.feedforward"],
        controller=row["controller.kind"], duration=float(row["simulation.duration"]),
        x0=row["simulation.initial_condition"], model=model,
        sample_time=float(row["controller.sample_time"]))
    return arm, ctrl, reference, {**kw, "reduce": Reduce(tol=float(row["simulation.tol"]),
                                                         t_f=tf)}


def _run_group(rows: list[dict[str, Any]]) -> dict[str, np.ndarray]:
    """Runs on one arm (same robot, stiffness, payload, damping, model): one reduced
    ``simulate`` call each (a run has its own plan)."""
    from flexjoint.models.arm import ElasticJointArm, perturbed_arm

    r0 = rows[0]
    nominal = ElasticJointArm.from_robot(r0["arm.robot"])
    arm = perturbed_arm(nominal, stiffness_scale=float(r0["arm.stiffness_scale"]),
                        payload_scale=float(r0["arm.payload_scale"]))
    if r0["arm.damping"]:
        arm = arm.replace(D=np.full(arm.n_joints, float(r0["arm.damping"])))
        nominal = nominal.replace(D=arm.D)
    model = nominal if r0["model.nominal"] else None
    return runs_one_by_one([_arm_run(arm, model, r) for r in rows], METRICS,
                           ARM_METRIC_COLUMNS)


#: the ``arm-track`` sweep command (:func:`flexjoint.studies.sweep.sweep_command` loads it)
ARM_TRACK = SweepCommand(
    name="arm-track", options=ARM_SWEEP_OPTIONS, aliases=_ARM_ALIASES,
    metrics=ARM_METRIC_COLUMNS, group_key=_group_key, run_group=_run_group, check=_check,
    best_metric="residual_rad",
    figure_metrics=("residual_rad", "peak_torque_Nm"))
