"""Motor-side joint friction of the true plant (issue 27, item 1): unknown to the controller.

Viscous + Coulomb friction with a smooth Stribeck curve, per joint, on the motor side::

    τ_f(θ̇) = b θ̇ + (F_c + (F_s − F_c) exp(−(θ̇/v_s)²)) tanh(θ̇/v_t)

``b`` [N·m·s/rad] viscous, ``F_c`` [N·m] Coulomb, ``F_s >= F_c`` [N·m] breakaway (static),
``v_s`` [rad/s] Stribeck velocity, ``v_t`` [rad/s] the smoothing velocity of the sign
(``tanh``: the friction is a smooth function of the rate, so RK4 integrates it; no stick
state). The motor equation of the plant becomes ``J_m θ̈ + K(θ − q) + τ_f(θ̇) = τ + d``.

:class:`FrictionJoint` is a :class:`~flexjoint.models.params.JointParams` with a
``friction`` field: pass it as the *plant* of :func:`flexjoint.simulate` and the nominal
``JointParams`` as the ``model=`` (the controller does not know the friction). Only the
``"digital"`` backend integrates it; the others refuse a plant with friction.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from flexjoint.errors import InvalidParameterError, suggest_keywords
from flexjoint.models.arm import ElasticJointArm
from flexjoint.models.params import JointParams

__all__ = ["JointFriction", "FrictionJoint", "FrictionArm", "FrictionError", "with_friction",
           "plant_friction", "joint_frictions"]


class FrictionError(InvalidParameterError):
    """A friction parameter out of range (a ValueError)."""


@suggest_keywords
@dataclass(frozen=True)
class JointFriction:
    """Viscous + Coulomb + Stribeck motor friction (module docstring); all >= 0."""

    viscous: float = 0.0           # b [N·m·s/rad]
    coulomb: float = 0.0           # F_c [N·m]
    static: float | None = None    # F_s [N·m] (default: F_c)
    stribeck_velocity: float = 0.05   # v_s [rad/s]
    smoothing_velocity: float = 0.005  # v_t [rad/s]

    def __post_init__(self) -> None:
        for name, unit in (("viscous", "N·m·s/rad"), ("coulomb", "N·m")):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
                    or not math.isfinite(float(v)) or float(v) < 0.0:
                raise FrictionError(f"JointFriction.{name} must be a finite number >= 0 {unit}, "
                                    f"got {v!r}; friction dissipates (0 = none)")
            object.__setattr__(self, name, float(v))
        fs = self.coulomb if self.static is None else self.static
        if isinstance(fs, bool) or not isinstance(fs, (int, float, np.integer, np.floating)) \
                or not math.isfinite(float(fs)) or float(fs) < 0.0:
            raise FrictionError(f"JointFriction.static must be a finite number >= 0 N·m, got "
                                f"{fs!r}")
        if float(fs) < self.coulomb:
            raise FrictionError(
                f"JointFriction.static (breakaway) {float(fs)!r} N·m must be >= coulomb "
                f"{self.coulomb!r} N·m; the Stribeck curve falls from F_s to F_c")
        object.__setattr__(self, "static", float(fs))
        for name in ("stribeck_velocity", "smoothing_velocity"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
                    or not math.isfinite(float(v)) or float(v) <= 0.0:
                raise FrictionError(f"JointFriction.{name} must be a finite number > 0 rad/s, "
                                    f"got {v!r}")
            object.__setattr__(self, name, float(v))

    @property
    def is_zero(self) -> bool:
        return self.viscous == 0.0 and self.coulomb == 0.0 and self.static == 0.0

    def torque(self, rate) -> np.ndarray:
        """τ_f(θ̇) [N·m] (numpy, elementwise)."""
        v = np.asarray(rate, dtype=float)
        x = v / self.stribeck_velocity
        return (self.viscous * v + (self.coulomb + (self.static - self.coulomb)
                                    * np.exp(-x * x)) * np.tanh(v / self.smoothing_velocity))

    def max_slope(self) -> float:
        """An upper bound of |dτ_f/dθ̇| [N·m·s/rad] (what the integrator must resolve)."""
        s = self.static
        return self.viscous + s / self.smoothing_velocity + 2.0 * s / self.stribeck_velocity

    def packed(self) -> np.ndarray:
        """``(b, F_c, F_s, v_s, v_t)`` for the kernel."""
        return np.array([self.viscous, self.coulomb, self.static, self.stribeck_velocity,
                         self.smoothing_velocity])

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@suggest_keywords
@dataclass(frozen=True)
class FrictionJoint(JointParams):
    """The single joint of :class:`JointParams` with motor-side :class:`JointFriction`."""

    friction: JointFriction = field(default_factory=JointFriction)

    def __post_init__(self) -> None:
        super().__post_init__()
        if not isinstance(self.friction, JointFriction):
            raise FrictionError(f"FrictionJoint.friction must be a JointFriction, got "
                                f"{type(self.friction).__name__}")

    @property
    def nominal(self) -> JointParams:
        """The same joint without friction (what the controller's model knows)."""
        return JointParams(K=self.K, J_m=self.J_m, J_l=self.J_l, Mgl=self.Mgl)

    def to_dict(self) -> dict[str, Any]:
        d = {"K": self.K, "J_m": self.J_m, "J_l": self.J_l, "Mgl": self.Mgl}
        d["friction"] = self.friction.to_dict()
        return d


@dataclass(frozen=True, eq=False)
class FrictionArm(ElasticJointArm):
    """An :class:`~flexjoint.models.arm.ElasticJointArm` with motor-side
    :class:`JointFriction` (one for every joint, or a tuple of one per joint) on top of its
    own viscous ``F_m``. ``replace()`` returns the plain arm (the nominal model)."""

    friction: Any = None

    def __post_init__(self) -> None:
        super().__post_init__()
        fr = self.friction
        items = fr if isinstance(fr, (tuple, list)) else (fr,)
        if not all(isinstance(f, JointFriction) for f in items) or (
                isinstance(fr, (tuple, list)) and len(fr) != self.n_joints):
            raise FrictionError(
                f"FrictionArm.friction must be a JointFriction or {self.n_joints} of them, "
                f"got {fr!r}")
        if isinstance(fr, list):
            object.__setattr__(self, "friction", tuple(fr))


def with_friction(plant, friction=None, **kw):
    """``plant`` (a JointParams or an ElasticJointArm) with motor-side friction
    (``JointFriction(**kw)`` when not given; for an arm one per joint or one for all)."""
    fr = JointFriction(**kw) if friction is None else friction
    if isinstance(plant, ElasticJointArm):
        fields_ = ("links", "K", "B", "D", "D_l", "F_m", "torque_limit", "gear_ratio", "name")
        return FrictionArm(**{k: getattr(plant, k) for k in fields_}, friction=fr)
    if not isinstance(plant, JointParams):
        raise InvalidParameterError(f"with_friction takes a JointParams or an ElasticJointArm,"
                                    f" got {type(plant).__name__}")
    return FrictionJoint(K=plant.K, J_m=plant.J_m, J_l=plant.J_l, Mgl=plant.Mgl,
                         friction=fr)


def joint_frictions(plant, n: int) -> list[JointFriction | None]:
    """Per joint: the friction of a plant (None where there is none or it is zero)."""
    fr = getattr(plant, "friction", None)
    items = list(fr) if isinstance(fr, (tuple, list)) else [fr] * n
    return [f if isinstance(f, JointFriction) and not f.is_zero else None for f in items]


def plant_friction(plant):
    """The friction of a plant (None when it has none or it is zero; for an arm the
    per-joint tuple or one JointFriction)."""
    fr = getattr(plant, "friction", None)
    if isinstance(fr, JointFriction):
        return None if fr.is_zero else fr
    if isinstance(fr, tuple) and any(not f.is_zero for f in fr):
        return fr
    return None
