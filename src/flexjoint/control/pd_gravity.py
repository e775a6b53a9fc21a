"""PD on the motor angle with gravity compensation (Tomei 1991), the textbook baseline.

For an elastic-joint arm (Spong's reduced model), Tomei (IEEE Trans. Automatic Control
36(10), 1991) shows that the regulator

    τ = g(q_d) + K_p (θ_d − θ) − K_d θ̇,        θ_d = q_d + K⁻¹ g(q_d)

makes the rest point ``q = q_d`` globally asymptotically stable for diagonal ``K_p, K_d > 0``
as long as ``K_p`` and the joint stiffness dominate the gravity gradient. On a moving motor
reference the derivative term uses ``e2 = θ̇_ref − θ̇`` (a PD on the tracking errors plus the
goal's constant gravity torque): no model-based acceleration term, which is what makes it the
baseline of the NTSMC laws.

In the error coordinates of eqs. 3-5 the law is ``u = −τ/B = −(g(q_d) + K_p e1 + K_d e2)/B``
per joint, so the controller carries the gravity torques at the goal and the model's motor
inertias (:meth:`PDGravity.for_arm`); ``φ`` is not used.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from flexjoint.control.base import DEFAULT_SAMPLE_TIME, Controller, check_sample_time
from flexjoint.errors import InvalidParameterError, check_positive, suggest_keywords

__all__ = ["PDGravity"]


def _vector(name: str, value, *, positive: bool) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.ndim != 1 or not np.all(np.isfinite(arr)):
        raise InvalidParameterError(f"{name} must be finite numbers (one per joint), got {value!r}")
    if positive and not np.all(arr > 0.0):
        raise InvalidParameterError(f"{name} must be > 0, got {arr.tolist()}")
    return arr


@suggest_keywords
@dataclass(frozen=True, eq=False)
class PDGravity(Controller):
    """PD + gravity compensation (Tomei 1991).

    Parameters
    ----------
    kp : float
        Proportional gain on the motor angle error [N·m/rad], > 0 (all joints).
    kd : float
        Derivative gain on the motor rate error [N·m·s/rad], > 0 (all joints).
    gravity : array_like, shape (n,)
        Gravity torques ``g(q_d)`` at the goal [N·m] (default 0: no compensation).
    motor_inertia : array_like, shape (n,)
        The model's motor inertias ``B`` [kg·m²] (``u = −τ/B``), > 0 (default 1).
    """

    kp: float = 100.0
    kd: float = 5.0
    gravity: Any = field(default=0.0)
    motor_inertia: Any = field(default=1.0)
    sample_time: float = DEFAULT_SAMPLE_TIME

    name: ClassVar[str] = "pd-gravity"
    n_states: ClassVar[int] = 0
    prefers_adaptive: ClassVar[bool] = True
    signal_names: ClassVar[tuple[str, ...]] = ("s",)

    def __post_init__(self) -> None:
        object.__setattr__(self, "sample_time", check_sample_time(self.sample_time))
        object.__setattr__(self, "kp", check_positive("kp", self.kp, unit="N·m/rad"))
        object.__setattr__(self, "kd", check_positive("kd", self.kd, unit="N·m·s/rad"))
        object.__setattr__(self, "gravity", _vector("gravity", self.gravity, positive=False))
        object.__setattr__(self, "motor_inertia",
                           _vector("motor_inertia", self.motor_inertia, positive=True))

    @classmethod
    def for_arm(cls, model, goal, *, kp: float = 100.0, kd: float = 5.0) -> PDGravity:
        """Gains for ``model`` (a Plant) regulating to the link angles ``goal`` [rad]."""
        goal = np.asarray(goal, dtype=float)
        _K, B = model.motor_model()
        return cls(kp=kp, kd=kd, gravity=np.asarray(model.gravity(goal), dtype=float),
                   motor_inertia=np.asarray(B, dtype=float))

    def motor_torque(self, e1, e2):
        """``τ = g(q_d) + k_p e1 + k_d e2`` [N·m] (arrays ``(..., n)``)."""
        return self.gravity + self.kp * np.asarray(e1) + self.kd * np.asarray(e2)

    def gains(self) -> dict[str, Any]:
        return {"kp": self.kp, "kd": self.kd, "gravity": self.gravity.tolist(),
                "motor_inertia": self.motor_inertia.tolist()}

    def _law(self, t, e1, e2, phi, z):
        tau = self.gravity + self.kp * e1 + self.kd * e2
        u = -tau / self.motor_inertia
        return u, np.zeros((*np.shape(u), 0)), {"s": np.zeros(np.shape(u))}
