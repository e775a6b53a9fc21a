"""Motor references and feed-forward torques of an elastic-joint arm from a link plan (flatness).

The link angles ``q`` are a flat output of Spong's reduced model with ``D = 0``: from the
link equation and the motor equation,

    θ_d = q_d + K⁻¹ (M(q_d) q̈_d + c(q_d, q̇_d) + g(q_d) + D_l q̇_d)        (exact)
    τ_ff = B θ̈_d + K (θ_d − q_d) + F_m θ̇_d

so ``θ̈_d`` needs the 4th derivative of ``q_d`` and the first two time derivatives of
``τ_l = M q̈ + c + g`` along the plan: closed form (truncated Taylor-series arithmetic) for
the built-in links, pinocchio's RNEA derivatives plus one 4th-order directional difference
for URDF links (relative error ~1e-10, see
:meth:`flexjoint.models.links.URDFLinks.inverse_dynamics_derivatives`). Driving the nominal
arm from the static equilibrium at ``q_d(0)`` with ``τ_ff`` makes the links follow ``q_d``
exactly (verified by simulation to 1e-8 rad in the tests).

Other readings (``mode``): ``"static"`` -- the paper's eq. 18 per joint,
``θ_d = q_d + K⁻¹ g(q_d)`` (statically exact, leaves the dynamic deflection to the
controller); ``"none"`` -- ``θ_d = q_d``.

With joint damping ``D != 0`` the deflection obeys ``K δ + D δ̇ = τ_l`` (a filter, not an
algebraic relation), so the exact reading requires ``D = 0`` and says so.
"""

from __future__ import annotations

import numpy as np

from flexjoint.errors import InvalidParameterError, check_array
from flexjoint.trajectories.joint_space import JointSpacePlan

__all__ = ["ArmMotorReference", "FEEDFORWARD_MODES"]

FEEDFORWARD_MODES = ("exact", "static", "none")


def _gravity_derivatives(links, qs):
    if hasattr(links, "gravity_derivatives"):
        return links.gravity_derivatives(qs)
    raise InvalidParameterError(  # pragma: no cover - every shipped link model has it
        f"{type(links).__name__} has no gravity_derivatives; the static reference needs it")


class ArmMotorReference:
    """Motor-angle reference ``θ_d`` (and ``τ_ff``) of an arm following a link plan.

    Parameters
    ----------
    arm : ElasticJointArm
        The model (nominal plant).
    plan : JointSpacePlan
        Link plan ``q_d`` (needs derivatives up to 4 for ``mode="exact"``, 2 otherwise).
    mode : {"exact", "static", "none"}
        See the module docstring.

    ``evaluate(t, order)`` returns ``(order + 1, *t.shape, n)`` like a plan (``order <= 2``)
    [rad, rad/s, rad/s²]; ``torque(t)`` the feed-forward motor torque ``(*t.shape, n)``
    [N·m].

    Raises
    ------
    InvalidParameterError
        An unknown ``mode``, a plan with another number of joints, a plan not smooth
        enough for ``mode`` (``"exact"`` needs 4 derivatives: use ``flat9``), or
        ``"exact"`` on an arm with joint damping.

    Examples
    --------
    >>> import math
    >>> import numpy as np
    >>> import flexjoint as fj
    >>> arm = fj.ElasticJointArm.from_robot("planar2")
    >>> plan = fj.joint_plan("flat9", [0.0, 0.0], [math.radians(60), math.radians(-30)], 1.5)
    >>> ref = fj.ArmMotorReference(arm, plan)          # mode "exact"
    >>> np.degrees(ref.evaluate(np.array([1.5]), 0)[0, 0]).round(4).tolist()  # motor [deg]
    [61.8919, -29.0265]
    """

    max_order = 2

    def __init__(self, arm, plan: JointSpacePlan, mode: str = "exact"):
        if mode not in FEEDFORWARD_MODES:
            raise InvalidParameterError(
                f"feedforward mode must be one of {', '.join(FEEDFORWARD_MODES)}, got {mode!r}")
        if plan.n_joints != arm.n_joints:
            raise InvalidParameterError(
                f"the plan has {plan.n_joints} joints but the arm has {arm.n_joints}; give one "
                "trajectory per joint")
        need = 4 if mode == "exact" else 2
        if plan.max_order < need:
            raise InvalidParameterError(
                f"feedforward {mode!r} needs the link plan's derivatives up to order {need}, the "
                f"plan gives {plan.max_order}; use a smoother family (flat9)")
        if mode == "exact" and np.any(arm.D != 0.0):
            raise InvalidParameterError(
                "the exact feedforward needs joint damping D = 0 (with D != 0 the deflection "
                "follows a filter, not an algebraic law); use mode='static' or set D = 0")
        self.arm = arm
        self.plan = plan
        self.mode = mode
        self.n_joints = arm.n_joints

    @property
    def t_f(self) -> float:
        return self.plan.t_f

    def _deflection(self, t):
        """``(δ, δ̇, δ̈)`` with ``θ_d = q_d + δ`` and the plan rows used, for ``mode != none``."""
        arm = self.arm
        if self.mode == "exact":
            qs = self.plan.evaluate(t, 4)
            tl = arm.links.inverse_dynamics_derivatives(qs)
            tl = tl + arm.D_l * qs[1:4]
        else:
            qs = self.plan.evaluate(t, 2)
            tl = _gravity_derivatives(arm.links, qs)
        return tl / arm.K, qs

    def evaluate(self, t, order: int = 2) -> np.ndarray:
        """``θ_d`` and derivatives up to ``order`` (<= 2), shape ``(order + 1, *t.shape, n)``.

        Parameters
        ----------
        t : float or array_like
            Times [s].
        order : int
            Highest derivative, 0, 1 or 2.

        Returns
        -------
        numpy.ndarray
            ``θ_d, θ̇_d, θ̈_d`` [rad, rad/s, rad/s²], shape ``(order + 1, *t.shape, n)``.

        Raises
        ------
        InvalidParameterError
            ``order`` outside 0..2.

        Examples
        --------
        >>> import math
        >>> import numpy as np
        >>> import flexjoint as fj
        >>> arm = fj.ElasticJointArm.from_robot("planar2")
        >>> plan = fj.joint_plan("flat9", [0.0, 0.0], [math.radians(60), math.radians(-30)], 1.5)
        >>> ref = fj.ArmMotorReference(arm, plan)
        >>> ref.evaluate(np.linspace(0.0, 1.5, 4)).shape
        (3, 4, 2)
        >>> bool(np.allclose(ref.evaluate(1.5, 0)[0], arm.static_motor_angle(plan.end)))
        True
        """
        if order > 2 or order < 0:
            raise InvalidParameterError(f"order must be 0, 1 or 2 for a motor reference, "
                                        f"got {order}")
        t = check_array("t", t)
        if self.mode == "none":
            return self.plan.evaluate(t, order)
        delta, qs = self._deflection(t)
        return qs[:order + 1] + delta[:order + 1]

    def link_reference(self, t, order: int = 2) -> np.ndarray:
        """The link plan ``q_d`` (and derivatives).

        Parameters
        ----------
        t : float or array_like
            Times [s].
        order : int
            Highest derivative.

        Returns
        -------
        numpy.ndarray
            ``q_d`` and its derivatives [rad, rad/s, ...], shape ``(order + 1, *t.shape, n)``.

        Examples
        --------
        >>> import math
        >>> import numpy as np
        >>> import flexjoint as fj
        >>> arm = fj.ElasticJointArm.from_robot("planar2")
        >>> plan = fj.joint_plan("flat9", [0.0, 0.0], [math.radians(60), math.radians(-30)], 1.5)
        >>> ref = fj.ArmMotorReference(arm, plan)
        >>> np.degrees(ref.link_reference(1.5, 0)[0]).round(4).tolist()   # the goal [deg]
        [60.0, -30.0]
        """
        return self.plan.evaluate(t, order)

    def torque(self, t) -> np.ndarray:
        """``τ_ff = B θ̈_d + K(θ_d − q_d) + F_m θ̇_d`` [N·m], shape ``(*t.shape, n)``.

        For ``mode="exact"`` this is the torque that makes the nominal arm follow the plan
        exactly (``K(θ_d − q_d) = τ_l``); for the other modes it is the torque the reference
        needs if the links followed ``q_d`` (no exactness claim).

        Parameters
        ----------
        t : float or array_like
            Times [s].

        Returns
        -------
        numpy.ndarray
            ``τ_ff`` [N·m], shape ``(*t.shape, n)``.

        Examples
        --------
        >>> import math
        >>> import numpy as np
        >>> import flexjoint as fj
        >>> arm = fj.ElasticJointArm.from_robot("planar2")
        >>> plan = fj.joint_plan("flat9", [0.0, 0.0], [math.radians(60), math.radians(-30)], 1.5)
        >>> ref = fj.ArmMotorReference(arm, plan)
        >>> bool(np.allclose(ref.torque(1.5), arm.gravity(plan.end)))   # at rest: g(q)
        True
        """
        th = self.evaluate(t, 2)
        q = self.plan.evaluate(t, 0)[0]
        a = self.arm
        return a.B * th[2] + a.K * (th[0] - q) + a.F_m * th[1]

    def initial_state(self) -> np.ndarray:
        """State on the reference at t = 0: links at rest at ``q_d(0)``, motors at ``θ_d(0)``.

        Returns
        -------
        numpy.ndarray
            ``(q, q̇, θ, θ̇)`` [rad, rad/s], shape ``(4n,)``.

        Examples
        --------
        >>> import math
        >>> import numpy as np
        >>> import flexjoint as fj
        >>> arm = fj.ElasticJointArm.from_robot("planar2")
        >>> plan = fj.joint_plan("flat9", [0.0, 0.0], [math.radians(60), math.radians(-30)], 1.5)
        >>> ref = fj.ArmMotorReference(arm, plan)
        >>> bool(np.allclose(ref.initial_state(), arm.rest_state([0.0, 0.0])))
        True
        """
        th = self.evaluate(np.zeros(()), 1)
        q = self.plan.evaluate(np.zeros(()), 1)
        return np.concatenate([q[0], q[1], th[0], th[1]])
