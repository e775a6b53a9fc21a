"""Collocated motor PD plus the plan's nominal feed-forward torque (the industrial loop).

For an elastic-joint arm (Spong's reduced model) the standard joint controller of industrial
and light-weight robots feeds the torque the nominal model needs to follow the plan and closes
a PD loop on the *motor* angle only (collocated: no link-side measurement):

    τ = τ_ff(t) + K_p (θ_d − θ) + K_d (θ̇_d − θ̇),
    τ_ff(t) = B̂ θ̈_d + K̂ (θ_d − q_d) + F̂_m θ̇_d

(De Luca & Book, "Robots with flexible elements", Springer Handbook of Robotics, ch. 11;
Tomei 1991 for the regulation case). ``θ_d, q_d`` are the plan's motor reference and link plan;
``τ_ff`` is :meth:`flexjoint.trajectories.arm_feedforward.ArmMotorReference.torque` (exact for
the flatness plan: on the nominal arm the loop then tracks with zero error).

Why it is robust to the joint stiffness: the feedback uses only the motor angle and rate, so
the loop is a passive PD spring-damper on each motor whatever ``K`` is (the stiffness error
enters only through the feed-forward, as a bounded torque error). The fixed-time NTSMC instead
cancels ``K̂(θ − q)/B̂`` with the *model's* stiffness; with a softer real spring the
uncancelled part acts as a negative stiffness on the motor error that its gains do not beat on
a stiff arm (docs/arm-vibration.md, "Why the fixed-time loop diverges").

Gains (:meth:`MotorPDFeedforward.for_arm`): ``K_p = stiffness_ratio · K̂`` per joint (the
motor is held ``stiffness_ratio`` times stiffer than its spring, so the link sees nearly the
held-motor modes the planners shape for), ``K_d = 2 ζ √((K_p + K̂) B̂)`` (damping ratio ``ζ``
of the motor-side mode with the link held).

In the error coordinates of eqs. 3-5 the law is ``u = −τ/B̂`` per joint; ``φ`` is not used.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from flexjoint.control.base import DEFAULT_SAMPLE_TIME, Controller, check_sample_time
from flexjoint.errors import InvalidParameterError, check_positive, suggest_keywords

__all__ = ["MotorPDFeedforward"]


def _per_joint(name: str, value, unit: str) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.ndim != 1 or arr.size == 0 or not np.all(np.isfinite(arr)):
        raise InvalidParameterError(
            f"{name} must be finite numbers [{unit}] (one per joint or one for all), got "
            f"{value!r}")
    if not np.all(arr > 0.0):
        raise InvalidParameterError(
            f"{name} must be > 0 {unit} (every joint), got {arr.tolist()}; pass positive gains")
    return arr


@suggest_keywords
@dataclass(frozen=True, eq=False)
class MotorPDFeedforward(Controller):
    """Motor-side PD plus the nominal feed-forward torque of the motor reference.

    Parameters
    ----------
    kp : float or array_like (n,)
        Proportional gain on ``e1 = θ_d − θ`` [N·m/rad], > 0.
    kd : float or array_like (n,)
        Derivative gain on ``e2 = θ̇_d − θ̇`` [N·m·s/rad], > 0.
    motor_inertia : float or array_like (n,)
        The model's motor inertias ``B̂`` [kg·m²] (``u = −τ/B̂``), > 0.
    reference : object, optional
        The motor reference whose ``torque(t)`` [N·m] is the feed-forward (an
        :class:`~flexjoint.trajectories.arm_feedforward.ArmMotorReference`); ``None``: no
        feed-forward (a plain motor PD).
    sample_time : float, default 5e-4
        Sample time of the digital controller [s] (zero-order hold); ``0``: continuous.

    Raises
    ------
    InvalidParameterError
        A gain or inertia <= 0 (or of the wrong length), a ``reference`` without a
        ``torque(t)`` method, a negative ``sample_time``.

    Examples
    --------
    Gains for the planar2 arm from its stiffness (``K_p = 10 K``, motor mode damped 0.7):

    >>> import math
    >>> import flexjoint as fj
    >>> from flexjoint.control.pd_feedforward import MotorPDFeedforward
    >>> arm = fj.ElasticJointArm.from_robot("planar2")
    >>> plan = fj.joint_plan("flat9", [0.0, 0.0], [math.radians(60), math.radians(-30)], 1.5)
    >>> ctrl = MotorPDFeedforward.for_arm(arm, fj.ArmMotorReference(arm, plan))
    >>> ctrl.kp.tolist()                               # N·m/rad
    [2000.0, 1000.0]
    """

    kp: Any = 2000.0
    kd: Any = 20.0
    motor_inertia: Any = 1.0
    reference: Any = field(default=None, repr=False)
    sample_time: float = DEFAULT_SAMPLE_TIME

    name: ClassVar[str] = "pd-feedforward"
    n_states: ClassVar[int] = 0
    prefers_adaptive: ClassVar[bool] = True
    signal_names: ClassVar[tuple[str, ...]] = ("s",)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "sample_time", check_sample_time(self.sample_time))
        set_(self, "kp", _per_joint("kp", self.kp, "N·m/rad"))
        set_(self, "kd", _per_joint("kd", self.kd, "N·m·s/rad"))
        set_(self, "motor_inertia", _per_joint("motor_inertia", self.motor_inertia, "kg·m²"))
        if self.reference is not None and not callable(getattr(self.reference, "torque", None)):
            raise InvalidParameterError(
                f"reference must have a torque(t) method (an ArmMotorReference), got "
                f"{type(self.reference).__name__}; build it with "
                "MotorPDFeedforward.for_arm(model, reference)")

    @classmethod
    def for_arm(cls, model, reference=None, *, stiffness_ratio: float = 10.0,
                zeta: float = 0.7) -> MotorPDFeedforward:
        """Gains for ``model`` (an ElasticJointArm): ``K_p = stiffness_ratio·K̂``,
        ``K_d = 2ζ√((K_p + K̂)B̂)``.

        Parameters
        ----------
        model : ElasticJointArm
            What the controller believes (``K``, ``B``).
        reference : ArmMotorReference, optional
            The motor reference whose ``torque(t)`` is fed forward.
        stiffness_ratio : float
            Motor PD stiffness relative to the joint spring, > 0 (default 10).
        zeta : float
            Damping ratio of the motor-side mode, > 0 (default 0.7).
        """
        ratio = check_positive("stiffness_ratio", stiffness_ratio)
        zeta = check_positive("zeta", zeta)
        K, B = (np.asarray(v, dtype=float) for v in model.motor_model())
        kp = ratio * K
        kd = 2.0 * zeta * np.sqrt((kp + K) * B)
        return cls(kp=kp, kd=kd, motor_inertia=B, reference=reference)

    def feedforward_torque(self, t) -> np.ndarray:
        """``τ_ff(t)`` [N·m] (zeros without a reference)."""
        if self.reference is None:
            return np.zeros(np.shape(t) + self.kp.shape)
        return np.asarray(self.reference.torque(np.asarray(t, dtype=float)), dtype=float)

    def gains(self) -> dict[str, Any]:
        return {"kp": self.kp.tolist(), "kd": self.kd.tolist(),
                "motor_inertia": self.motor_inertia.tolist(),
                "feedforward": "none" if self.reference is None
                else f"{type(self.reference).__name__}.torque"}

    def _law(self, t, e1, e2, phi, z):
        e1 = np.asarray(e1, dtype=float)
        tau = self.kp * e1 + self.kd * np.asarray(e2, dtype=float)
        if self.reference is not None:
            ff = self.feedforward_torque(t)         # (*shape(t), n)
            if np.ndim(t) > 0 and ff.ndim < tau.ndim:
                # t an array of times (the driver's post-run evaluation): time is the first
                # axis of the errors (N, *batch, n); put the batch axes between
                ff = ff.reshape(*ff.shape[:-1], *(1,) * (tau.ndim - ff.ndim), ff.shape[-1])
            tau = tau + ff
        u = -tau / self.motor_inertia
        return u, np.zeros((*np.shape(u), 0)), {"s": np.zeros(np.shape(u))}
