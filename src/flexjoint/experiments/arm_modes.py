"""Studies of the arm modes and of the modal residual estimate (issue 12; data only, no I/O).

* :func:`path_modes_study` -- the held-motor frequencies along a quintic move (the figure of
  :func:`flexjoint.presentation.plotting.arm_modes.path_modes_figure`);
* :func:`modal_accuracy_sweep` -- the modal estimate (adiabatic, frozen, linear) against the
  nonlinear simulation as the move grows (planar2 from (0°, 0°), per-joint moves 1°..60°,
  quintic and HOTP), the numbers behind docs/arm-modes.md.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["path_modes_study", "modal_accuracy_sweep"]


def _arm(robot):
    from flexjoint.models.arm import ElasticJointArm

    return ElasticJointArm.from_robot(robot) if isinstance(robot, str) else robot


def _static_plan(arm, family, start, goal, t_f, eps6):
    from flexjoint.optimize.arm_problem import ArmPlan
    from flexjoint.trajectories.arm_feedforward import ArmMotorReference
    from flexjoint.trajectories.joint_space import joint_plan

    lp = joint_plan(family, start, goal, t_f, eps6=eps6)
    return ArmPlan(name=family, link_plan=lp, motor_reference=ArmMotorReference(arm, lp, "static"),
                   duration_s=float(lp.t_f))


def path_modes_study(robot="planar2", start_deg=(0.0, 0.0), goal_deg=(60.0, -30.0),
                     t_f: float = 1.5, n: int = 101, loop=None) -> dict[str, Any]:
    """Held-motor modes along the quintic ``start → goal`` (angles in degrees) [Hz]; with
    ``loop`` (e.g. ``"pd-feedforward"``) also the link modes in that motor PD loop."""
    from flexjoint.analysis.arm_vibration import modes_along_path
    from flexjoint.trajectories.joint_space import joint_plan

    arm = _arm(robot)
    lp = joint_plan("quintic", np.radians(start_deg), np.radians(goal_deg), t_f)
    pm = modes_along_path(arm, lp, n=n, loop=loop)
    out = {"robot": arm.name, "start_deg": list(start_deg), "goal_deg": list(goal_deg),
           "t_f": t_f, "t": pm.t, "q": pm.q, "frequencies_hz": pm.frequencies_hz,
           "variation": pm.variation}
    if loop is not None:
        out.update(loop=loop if isinstance(loop, str) else "motor-pd",
                   loop_frequencies_hz=pm.loop_frequencies_hz, loop_damping=pm.loop_damping)
    return out


def modal_accuracy_sweep(robot="planar2", moves_deg=(1, 2, 5, 10, 15, 20, 30, 40, 50, 60),
                         families=("quintic", "hotp"), direction=(1.0, -1.0), t_f: float = 1.5,
                         eps6: float = 0.5, settle: float = 1.5,
                         controller: str = "fixed-time") -> dict[str, Any]:
    """Modal estimates vs the simulated residual for growing moves from rest at 0.

    The goal of a move of size ``d`` is ``d · direction`` [deg]; the motors track the static
    reference (eq. 18). ``controller="fixed-time"`` (default): the fixed-time NTSMC (= exact
    motor tracking on the nominal arm), estimates ``adiabatic``, ``frozen``, ``linear``
    (ideal motor). ``controller="pd-feedforward"``: the motor PD loop, estimates
    ``adiabatic`` and ``frozen`` *in that loop* (``modal_residual(..., loop=)``) and
    ``ideal_adiabatic`` (the ideal-motor estimate, for contrast).
    Returns ``{"rows": [{"family", "move_deg", "simulated_rad", "<estimate>_rad", ...}, ...],
    "estimates": [...], ...}``.
    """
    from flexjoint.analysis.arm_vibration import modal_residual, simulated_residual
    from flexjoint.errors import InvalidParameterError

    if controller not in ("fixed-time", "pd-feedforward"):
        raise InvalidParameterError(
            f"controller must be 'fixed-time' or 'pd-feedforward', got {controller!r}")
    loop = "pd-feedforward" if controller == "pd-feedforward" else None
    estimates = (("adiabatic", "frozen", "ideal_adiabatic") if loop else
                 ("adiabatic", "frozen", "linear"))
    arm = _arm(robot)
    direction = np.asarray(direction, dtype=float)
    start = np.zeros(arm.n_joints)
    rows = []
    for fam in families:
        for d in moves_deg:
            goal = np.radians(float(d) * direction)
            plan = _static_plan(arm, fam, start, goal, t_f, eps6)
            # the modal estimates are continuous-time theory: checked on the continuous loop
            sim = simulated_residual(arm, plan, settle=settle, rtol=1e-11, atol=1e-13,
                                     controller=controller, sample_time=0.0)
            row = {"family": fam, "move_deg": float(d), "simulated_rad": sim.residual_rad}
            for est in estimates:
                modes, lp = (("adiabatic", None) if est == "ideal_adiabatic" else (est, loop))
                row[f"{est}_rad"] = modal_residual(arm, plan, modes=modes, settle=settle,
                                                   loop=lp).residual_rad
            rows.append(row)
    return {"robot": arm.name, "direction": direction.tolist(), "t_f": t_f, "eps6": eps6,
            "settle": settle, "controller": controller, "estimates": list(estimates),
            "rows": rows}
