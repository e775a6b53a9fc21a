"""Sweeps of ``flexjoint arm track``: the ``arm-track`` command of :mod:`flexjoint.studies.sweep`.

Every run is one :func:`flexjoint.analysis.arm_tracking.track_arm` call: a built-in robot
(``arm.robot``), its joint stiffness scaled by ``arm.stiffness_scale`` and its payload (the last
link's mass and inertia) by ``arm.payload_scale`` (:func:`flexjoint.models.arm.perturbed_arm`),
joint damping ``arm.damping`` on every joint; the controller's model is that arm, or with
``model.nominal=true`` the unperturbed robot (so the two scales are a model mismatch, the
robustness question); a rest-to-rest move from ``move.start_deg.J`` to
``move.goal_deg.J`` (joint ``J`` = 1..n, degrees; unset joints stay at 0) in ``move.tf`` seconds
with the plan family ``move.plan``, the motor reference ``controller.feedforward`` and the
per-joint law ``controller.kind``. The result row holds ``arm track``'s metrics reduced over the
joints (the largest residual, convergence time and peak torque) and whether a run diverged.

Designs, seeding, chunks, resume and executors are the sweep's (:func:`run_sweep` with a
``SweepDesign(command="arm-track")``, ``flexjoint sweep --command arm-track``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from flexjoint.analysis.arm_tracking import ARM_CONTROLLERS, ARM_FEEDFORWARD, ARM_PLANS, ARM_X0
from flexjoint.errors import InvalidParameterError
from flexjoint.studies.sweep_spec import SweepCommand, _Opt, require_duration_after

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
    "simulation.duration": _Opt(3.0, "pos", unit="s"),
    "simulation.initial_condition": _Opt("on_reference", "choice", ARM_X0),
    "simulation.tol": _Opt(1e-3, "pos", unit="rad"),
}
_PER_JOINT = tuple(k for k in ARM_SWEEP_OPTIONS if k.startswith(("move.start_deg.",
                                                                  "move.goal_deg.")))
_ARM_ALIASES = {"simulation.x0": "simulation.initial_condition",
                "move.plan_family": "move.plan"}

#: per-run result columns (SI units; reduced over the joints); ``fallback`` is 1 where
#: ``solver="auto"`` re-ran the run with the fixed step (its adaptive step collapsed), and a
#: run that diverged (status DIVERGED, or any failure) has ``diverged`` set and no metrics
ARM_METRIC_COLUMNS = ("residual_vibration_rad", "convergence_time_s", "peak_motor_torque_Nm",
                      "saturated", "fallback", "diverged")


def _joints_of(robot: str) -> int:
    from flexjoint.models.arm import ElasticJointArm

    return ElasticJointArm.from_robot(robot).n_joints


def _check(design) -> None:
    """Every run is valid: joints exist, duration > tf, the move is not empty, exact
    feed-forward only without damping (checked on the design's ranges)."""
    robots = _choices_in(design, "arm.robot")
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
    _, damp_hi = design.value_range("arm.damping")
    if damp_hi > 0 and "exact" in _choices_in(design, "controller.feedforward"):
        raise InvalidParameterError(
            "controller.feedforward=exact needs arm.damping=0 (with joint damping the "
            "deflection follows a filter); use --set controller.feedforward=static")


def _choices_in(design, key: str) -> set:
    for k, v in design.grid:
        if k == key:
            return set(v)
    return {design.base[key]}


def _group_key(row: Mapping[str, Any]) -> tuple:
    return (row["arm.robot"], row["arm.stiffness_scale"], row["arm.payload_scale"],
            row["arm.damping"], row["model.nominal"])


def _run_group(rows: list[dict[str, Any]]) -> dict[str, np.ndarray]:
    """Runs on one arm (same robot, stiffness, payload, damping): one track_arm call each."""
    from flexjoint.analysis.arm_tracking import track_arm
    from flexjoint.errors import SimulationDivergedError
    from flexjoint.models.arm import ElasticJointArm, perturbed_arm

    r0 = rows[0]
    nominal = ElasticJointArm.from_robot(r0["arm.robot"])
    arm = perturbed_arm(nominal, stiffness_scale=float(r0["arm.stiffness_scale"]),
                        payload_scale=float(r0["arm.payload_scale"]))
    n = arm.n_joints
    if r0["arm.damping"]:
        arm = arm.replace(D=np.full(n, float(r0["arm.damping"])))
        nominal = nominal.replace(D=arm.D)
    model = nominal if r0["model.nominal"] else None
    B = len(rows)
    out = {k: np.full(B, np.nan) for k in ARM_METRIC_COLUMNS[:-1]}
    failed = np.zeros(B, dtype=bool)
    for i, r in enumerate(rows):
        start = np.radians([r[f"move.start_deg.{j}"] for j in range(1, n + 1)])
        goal = np.radians([r[f"move.goal_deg.{j}"] for j in range(1, n + 1)])
        try:
            res, m = track_arm(arm, goal, start=start, tf=float(r["move.tf"]),
                               plan=r["move.plan"], feedforward=r["controller.feedforward"],
                               controller=r["controller.kind"],
                               duration=float(r["simulation.duration"]),
                               x0=r["simulation.initial_condition"],
                               tol=float(r["simulation.tol"]), model=model)
        except SimulationDivergedError:
            failed[i] = True
            continue
        out["fallback"][i] = float(m["fallback"] is not None)
        if not m["success"] or not math.isfinite(m["residual_vibration_rad"]):
            failed[i] = True
            continue
        conv = m["convergence_time_s"]
        out["residual_vibration_rad"][i] = m["residual_vibration_rad"]
        out["convergence_time_s"][i] = (np.nan if any(c is None for c in conv)
                                        else max(conv))
        out["peak_motor_torque_Nm"][i] = max(m["peak_motor_torque_Nm"])
        out["saturated"][i] = float(m["saturated"])
    out["diverged"] = failed
    return out


#: the ``arm-track`` sweep command (:func:`flexjoint.studies.sweep.sweep_command` loads it)
ARM_TRACK = SweepCommand(
    name="arm-track", options=ARM_SWEEP_OPTIONS, aliases=_ARM_ALIASES,
    metrics=ARM_METRIC_COLUMNS, group_key=_group_key, run_group=_run_group, check=_check,
    best_metric="residual_vibration_rad",
    figure_metrics=("residual_vibration_rad", "peak_motor_torque_Nm"))
