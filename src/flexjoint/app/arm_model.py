"""The app's arm model layer (planar2): settings -> ``fj.simulate`` -> the ``arm track`` numbers.

Mirrors ``flexjoint arm track --robot planar2`` (:mod:`flexjoint.cli.arm`): the same plan
(:func:`~flexjoint.trajectories.joint_space.joint_plan`), motor reference (exact
:class:`~flexjoint.trajectories.arm_feedforward.ArmMotorReference`, or the plan with the
static/no feed-forward), controllers (fixed-time NTSMC with ξ = 0.35, finite-time NTSMC, PD +
gravity at the goal), step (1e-4 s for the finite-time law, else 1e-3 s), tolerances and
metrics, so the app and the CLI give the same numbers. No Panel here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flexjoint.analysis.arm_tracking import ARM_CONTROLLERS, ARM_FEEDFORWARD, ARM_PLANS

__all__ = ["ARM_DEFAULTS", "ArmOutcome", "evaluate_arm", "forward_kinematics", "drawn_angles"]

#: settings of the arm tab (angles in degrees); defaults as ``flexjoint arm track``
ARM_DEFAULTS: dict[str, Any] = {
    "start1_deg": 0.0, "start2_deg": 0.0, "goal1_deg": 60.0, "goal2_deg": -30.0,
    "tf": 1.5, "duration": 3.0, "plan": "flat9", "feedforward": "exact",
    "controller": "pd-feedforward",
}
_CHOICES = {"plan": ARM_PLANS, "feedforward": ARM_FEEDFORWARD, "controller": ARM_CONTROLLERS}


@dataclass
class ArmOutcome:
    """Result of :func:`evaluate_arm`: ``errors`` (field -> message) or the run and numbers."""

    settings: dict[str, Any]
    errors: dict[str, str] = field(default_factory=dict)
    arm: Any = None
    result: Any = None
    t: Any = None
    q: Any = None
    theta: Any = None
    q_ref: Any = None
    tau: Any = None
    numbers: dict[str, Any] | None = None
    modes_t: Any = None
    modes_hz: Any = None

    @property
    def ok(self) -> bool:
        return not self.errors and self.numbers is not None


def forward_kinematics(q, l1: float, l2: float) -> np.ndarray:
    """Planar2 joint positions: base, elbow, tip ``(..., 3, 2)`` [m] for link angles ``q``
    ``(..., 2)`` [rad] (``q1`` from +x, ``q2`` relative to link 1; gravity along −y)."""
    q = np.asarray(q, dtype=float)
    a1, a12 = q[..., 0], q[..., 0] + q[..., 1]
    elbow = np.stack([l1 * np.cos(a1), l1 * np.sin(a1)], axis=-1)
    tip = elbow + np.stack([l2 * np.cos(a12), l2 * np.sin(a12)], axis=-1)
    return np.stack([np.zeros_like(elbow), elbow, tip], axis=-2)


def drawn_angles(q, theta, exaggerate: float) -> np.ndarray:
    """Link angles drawn with the deflection ``q − θ`` scaled by ``exaggerate`` [rad]."""
    q, theta = np.asarray(q, dtype=float), np.asarray(theta, dtype=float)
    return theta + exaggerate * (q - theta)


def evaluate_arm(settings: Mapping[str, Any]) -> ArmOutcome:
    """Simulate planar2 for ``settings`` exactly as ``flexjoint arm track`` does.

    Never raises for bad input: the library's message lands in ``errors``.
    """
    from flexjoint.analysis.arm_tracking import track_arm
    from flexjoint.analysis.modes import held_motor_modes
    from flexjoint.errors import FlexjointError
    from flexjoint.models.arm import ElasticJointArm
    from flexjoint.trajectories.joint_space import joint_plan

    s = {**ARM_DEFAULTS, **{k: v for k, v in settings.items() if k in ARM_DEFAULTS}}
    out = ArmOutcome(settings=s)
    for k in set(settings) - set(ARM_DEFAULTS):
        out.errors[k] = f"unknown arm setting {k!r}; known: {', '.join(ARM_DEFAULTS)}"
    for k, choices in _CHOICES.items():
        if s[k] not in choices:
            out.errors[k] = f"{k} must be one of {', '.join(choices)}, got {s[k]!r}"
    for k in ("start1_deg", "start2_deg", "goal1_deg", "goal2_deg", "tf", "duration"):
        try:
            v = float(s[k])
        except (TypeError, ValueError):
            out.errors[k] = f"{k} must be a number, got {s[k]!r}"
            continue
        if not math.isfinite(v):
            out.errors[k] = f"{k} must be finite, got {s[k]!r}"
        s[k] = v
    if out.errors:
        return out
    if not s["duration"] > s["tf"]:
        out.errors["duration"] = (
            f"duration must be > tf (the residual vibration is measured after t_f), got "
            f"{s['duration']!r} s <= {s['tf']!r} s")
        return out
    try:
        arm = ElasticJointArm.from_robot("planar2")
        start = np.radians([s["start1_deg"], s["start2_deg"]])
        goal = np.radians([s["goal1_deg"], s["goal2_deg"]])
        try:
            plan = joint_plan(s["plan"], start, goal, s["tf"])
        except (FlexjointError, ValueError, TypeError) as exc:
            out.errors["tf"] = str(exc)
            return out
        # the run and the metrics of `flexjoint arm track` (one library call)
        res, out.numbers = track_arm(arm, goal, start=start, tf=s["tf"], plan=s["plan"],
                                     feedforward=s["feedforward"], controller=s["controller"],
                                     duration=s["duration"], x0="rest_at_zero")  # --x0 default
    except (FlexjointError, ValueError, TypeError, RuntimeError) as exc:
        out.errors["_"] = str(exc)
        return out
    n = arm.n_joints
    t, x = res.t, res.x
    q = x[:, :n]
    tau = arm.clip_torque(res.per_joint("tau"))
    # held-motor mode frequencies along the path (25 poses)
    idx = np.linspace(0, t.size - 1, 25).round().astype(int)
    out.modes_t = t[idx]
    out.modes_hz = np.array([held_motor_modes(arm, q[i]).frequencies_hz for i in idx])
    out.arm, out.result, out.t, out.q, out.tau = arm, res, t, q, tau
    out.theta = x[:, 2 * n:3 * n]
    out.q_ref = plan.evaluate(t, 0)[0]
    return out
