"""PD on the motor angle with gravity compensation (Tomei 1991), the textbook baseline.

For an elastic-joint arm (Spong's reduced model), Tomei (IEEE TAC 36(10), 1991) shows that

    τ = g(q_d) + K_p (θ_d − θ) − K_d θ̇,        θ_d = q_d + K⁻¹ g(q_d)

globally stabilises the rest point ``q = q_d`` for any positive definite ``K_p, K_d`` as long
as ``K_p`` and the joint stiffness dominate the gravity gradient. On a moving reference the
same law with ``e2 = θ̇_d − θ̇`` in the derivative term tracks approximately; it has no
model-based acceleration term, which is the point of comparing it with the NTSMC laws.
In the arm kernels the gravity term is written ``K̂(θ_ref − q_d)``: equal to ``g(q_d)`` for the
static (eq. 18) reference, and the full reference spring torque for the exact one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from flexjoint.errors import check_positive, suggest_keywords

__all__ = ["PDGravity"]


@suggest_keywords
@dataclass(frozen=True)
class PDGravity:
    """PD + gravity compensation gains (same for every joint).

    Parameters
    ----------
    kp : float
        Proportional gain on the motor angle error [N·m/rad], > 0.
    kd : float
        Derivative gain on the motor rate error [N·m·s/rad], > 0.
    """

    kp: float = 100.0
    kd: float = 5.0

    name: ClassVar[str] = "pd-gravity"
    n_states: ClassVar[int] = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "kp", check_positive("kp", self.kp, unit="N·m/rad"))
        object.__setattr__(self, "kd", check_positive("kd", self.kd, unit="N·m·s/rad"))

    def motor_torque(self, theta_ref, theta_ref_dot, theta, theta_dot, gravity_ref):
        """``τ = g(q_d) + k_p (θ_ref − θ) + k_d (θ̇_ref − θ̇)`` [N·m] (arrays ``(..., n)``)."""
        return gravity_ref + self.kp * (theta_ref - theta) + self.kd * (theta_ref_dot - theta_dot)

    def gains(self) -> dict[str, float]:
        return {"kp": self.kp, "kd": self.kd}
