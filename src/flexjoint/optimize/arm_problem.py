"""The rest-to-rest move of an elastic-joint arm and the plan a planner returns (issue 12).

One :class:`ArmMove` describes the problem every arm planner solves (``flexjoint arm compare``
runs them all on one move); every planner returns an :class:`ArmPlan`:

* ``link_plan`` -- the link-side plan ``q_d(t)`` (a :class:`JointSpacePlan`, or any object with
  ``evaluate(t, order) -> (order + 1, *t.shape, n)``, ``t_f``, ``start``, ``end``, ``n_joints``);
* ``motor_reference`` -- what the motors are commanded to follow, ``θ_d(t)`` with the same
  ``evaluate`` contract (e.g. :class:`~flexjoint.trajectories.arm_feedforward.ArmMotorReference`
  in ``"static"`` or ``"exact"`` mode, or a shaped / time-varying-shaped reference);
* ``feedforward`` -- the ``feedforward=`` of :func:`flexjoint.simulate` that goes with it
  (``"none"`` when ``motor_reference`` already contains the deflection).

The motion model behind the modal residual estimate: the motors follow ``motor_reference``
(ideal motor tracking, which the closed loop approximates), the links respond through the joint
springs, ``M(q) q̈ + c + g(q) = K (θ_d − q)``; after the move the residual oscillation about the
goal is the superposition of the held-motor modes at the goal pose.

Angles in radians, times in seconds, torques in N·m.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flexjoint.errors import InvalidParameterError, check_array, check_positive

__all__ = ["ArmMove", "ArmPlan", "CONTROLLERS", "plan_quintic"]

#: closed-loop controllers of an arm move (``"open-loop"``: the nominal feed-forward torque of
#: the motor reference replayed without feedback)
CONTROLLERS = ("fixed-time", "finite-time", "pd-gravity", "pd-feedforward", "open-loop")


def _joint_limits(arm):
    """``(lower, upper)`` link-angle limits of the arm's links [rad], or ``None``."""
    lo = getattr(arm.links, "lower_limits", None)
    hi = getattr(arm.links, "upper_limits", None)
    if lo is None or hi is None:
        return None
    return np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)


@dataclass(frozen=True)
class ArmMove:
    """A rest-to-rest move of an elastic-joint arm, and how plans for it are judged.

    Parameters
    ----------
    arm : ElasticJointArm
        The nominal model (what planners know).
    start, goal : array_like, shape (n,)
        Link angles at rest [rad]; inside the URDF joint limits when the links have them.
    t_f : float
        Nominal duration of the move [s] (planners that shape or optimise the duration
        report their own ``ArmPlan.duration_s``).
    torque_limit : array_like, shape (n,), optional
        Per-joint motor torque limits [N·m] (``None``: unlimited).
    controller : {"pd-feedforward", "fixed-time", "finite-time", "pd-gravity", "open-loop"}
        How the plan is executed when it is checked by simulation (default
        ``"pd-feedforward"``: the collocated motor PD + the plan's nominal feed-forward, the
        loop that stays stable over the stiffness band on every shipped arm; docs/arms.md,
        "The default loop"; ``"fixed-time"``: the paper's NTSMC, which runs away a few per
        cent below the model stiffness on a stiff arm).
    settle : float
        Time after the end of the plan over which the residual vibration is measured [s].
    stiffness_band : tuple of float
        Relative stiffness scales ``(low, high)`` of the robustness band (default ±20 %).
    payload_scale : float
        Payload mass scale of the robustness check (default 1.5 = +50 %).

    Raises
    ------
    InvalidParameterError
        A start or goal of the wrong length or outside the joint limits, a non-positive
        duration, an unknown controller, or a band that does not contain 1.

    Examples
    --------
    >>> import numpy as np
    >>> import flexjoint as fj
    >>> arm = fj.ElasticJointArm.from_robot("planar2")
    >>> move = fj.ArmMove(arm, np.radians([0, 0]), np.radians([60, -30]))
    >>> move.t_f, move.controller
    (1.5, 'pd-feedforward')
    """

    arm: Any
    start: Any
    goal: Any
    t_f: float = 1.5
    torque_limit: Any = None
    controller: str = "pd-feedforward"
    settle: float = 1.5
    stiffness_band: tuple[float, float] = (0.8, 1.2)
    payload_scale: float = 1.5

    def __post_init__(self) -> None:
        n = int(self.arm.n_joints)
        set_ = object.__setattr__
        for name in ("start", "goal"):
            v = check_array(name, getattr(self, name), ndim=1)
            if v.shape != (n,):
                raise InvalidParameterError(
                    f"{name} must have {n} values (one per joint of {self.arm.name}), got "
                    f"{v.size}")
            set_(self, name, v.copy())
        lim = _joint_limits(self.arm)
        if lim is not None:
            lo, hi = lim
            for name in ("start", "goal"):
                v = getattr(self, name)
                for j in range(n):
                    if not lo[j] <= v[j] <= hi[j]:
                        raise InvalidParameterError(
                            f"{name}[{j + 1}] = {np.degrees(v[j]):.6g} deg is outside joint "
                            f"{j + 1}'s "
                            f"limits [{np.degrees(lo[j]):.6g}, {np.degrees(hi[j]):.6g}] deg of "
                            f"{self.arm.name}; choose an angle inside them")
        set_(self, "t_f", check_positive("t_f", self.t_f, unit="s"))
        set_(self, "settle", check_positive("settle", self.settle, unit="s"))
        if self.torque_limit is not None:
            tl = np.broadcast_to(np.asarray(self.torque_limit, dtype=float), (n,)).copy() \
                if np.ndim(self.torque_limit) == 0 else check_array("torque_limit",
                                                                     self.torque_limit, ndim=1)
            if tl.shape != (n,) or not np.all(tl > 0.0):
                raise InvalidParameterError(
                    f"torque_limit must be {n} positive values [N·m] (or one for all joints), "
                    f"got {np.asarray(self.torque_limit).tolist()}")
            set_(self, "torque_limit", tl)
        if self.controller not in CONTROLLERS:
            raise InvalidParameterError(
                f"controller must be one of {', '.join(CONTROLLERS)}, got {self.controller!r}")
        lo_s, hi_s = (float(v) for v in self.stiffness_band)
        if not 0.0 < lo_s <= 1.0 <= hi_s:
            raise InvalidParameterError(
                f"stiffness_band must be (low, high) with 0 < low <= 1 <= high, got "
                f"{self.stiffness_band}")
        set_(self, "stiffness_band", (lo_s, hi_s))
        set_(self, "payload_scale", check_positive("payload_scale", self.payload_scale))

    @property
    def n_joints(self) -> int:
        return int(self.arm.n_joints)

    @property
    def distance(self) -> np.ndarray:
        """``goal − start`` per joint [rad]."""
        return self.goal - self.start


@dataclass
class ArmPlan:
    """What an arm planner returns.

    Attributes
    ----------
    name : str
        Planner name (``quintic``, ``hotp-pso``, ``zvd-multimode``, ``time-varying-shaping``,
        ``flatness``, ``robust-minmax``, ...).
    link_plan : object
        Link plan ``q_d(t)`` (``evaluate(t, order)``).
    motor_reference : object
        Motor reference ``θ_d(t)`` the controller tracks (``evaluate(t, order)``, order <= 2).
    feedforward : str
        ``feedforward=`` of :func:`flexjoint.simulate` that goes with ``motor_reference``.
    duration_s : float
        Time at which the commanded motion ends (plan plus shaper) [s].
    success : bool
        ``False`` when the planner's optimiser did not converge or a constraint is violated;
        ``message`` says which (never a silent best-so-far).
    message : str
        What happened.
    info : dict
        Planner-specific data (optimum parameters, shaper impulses, seed, evaluations...).

    Examples
    --------
    >>> import numpy as np
    >>> import flexjoint as fj
    >>> arm = fj.ElasticJointArm.from_robot("planar2")
    >>> move = fj.ArmMove(arm, np.radians([0, 0]), np.radians([60, -30]), t_f=1.5)
    >>> plan = fj.plan_quintic(move)
    >>> plan.name, plan.duration_s, plan.success                  # duration [s]
    ('quintic', 1.5, True)
    """

    name: str
    link_plan: Any
    motor_reference: Any
    feedforward: str = "none"
    duration_s: float = float("nan")
    success: bool = True
    message: str = ""
    info: dict = field(default_factory=dict)


# ------------------------------------------------------- the baseline plan every planner shares
def _static_reference(move: ArmMove, plan):
    from flexjoint.trajectories.arm_feedforward import ArmMotorReference

    return ArmMotorReference(move.arm, plan, "static")


def plan_quintic(move: ArmMove, *, t_f: float | None = None) -> ArmPlan:
    """The quintic per joint over ``t_f`` (default ``move.t_f``), static motor reference.

    Parameters
    ----------
    move : ArmMove
        The move (arm, start and goal [rad], nominal duration).
    t_f : float, optional
        Duration [s] (default ``move.t_f``), > 0.

    Returns
    -------
    ArmPlan
        ``name="quintic"``; the motor reference is the static eq. 18 reading
        ``q_d + K⁻¹ g(q_d)``.

    Raises
    ------
    InvalidParameterError
        ``t_f`` not finite and > 0.

    Examples
    --------
    >>> import numpy as np
    >>> import flexjoint as fj
    >>> arm = fj.ElasticJointArm.from_robot("planar2")
    >>> move = fj.ArmMove(arm, np.radians([0, 0]), np.radians([60, -30]), t_f=1.5)
    >>> plan = fj.plan_quintic(move)
    >>> plan.name, plan.duration_s, plan.success
    ('quintic', 1.5, True)
    """
    from flexjoint.trajectories.joint_space import joint_plan

    tf = move.t_f if t_f is None else check_positive("t_f", t_f, unit="s")
    plan = joint_plan("quintic", move.start, move.goal, tf)
    return ArmPlan("quintic", plan, _static_reference(move, plan), "none", float(tf), True,
                   f"quintic over {tf:.6g} s, static motor reference (eq. 18)",
                   {"t_f_s": float(tf)})
