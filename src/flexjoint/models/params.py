"""Physical parameters of the single-link flexible-joint manipulator (Table 1, section 4.1)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

from flexjoint.errors import check_positive, check_real, reject_unknown, suggest_keywords

__all__ = ["JointParams"]


@suggest_keywords
@dataclass(frozen=True)
class JointParams:
    """Single-link flexible-joint parameters (SI units).

    Parameters
    ----------
    K : float
        Joint stiffness [N·m/rad], > 0.
    J_m : float
        Motor rotor inertia [kg·m²], > 0.
    J_l : float
        Link inertia [kg·m²], > 0.
    Mgl : float
        Gravity torque amplitude M·g·l [N·m], >= 0 (0 removes gravity).
    """

    K: float
    J_m: float
    J_l: float
    Mgl: float

    def __post_init__(self) -> None:
        for name, unit in (("K", "N·m/rad"), ("J_m", "kg·m²"), ("J_l", "kg·m²")):
            object.__setattr__(
                self, name, check_positive(f"JointParams.{name}", getattr(self, name), unit=unit)
            )
        mgl = check_real("JointParams.Mgl", self.Mgl)
        if mgl < 0.0:
            from flexjoint.errors import InvalidParameterError

            raise InvalidParameterError(
                f"JointParams.Mgl must be >= 0 N·m, got {mgl!r} N·m; pass the gravity torque "
                "M·g·l as a non-negative number (0 disables gravity)"
            )
        object.__setattr__(self, "Mgl", mgl)

    @classmethod
    def paper(cls) -> JointParams:
        """The parameters of section 4.1: K = 120 N·m/rad, J_m = 10, J_l = 8 kg·m², Mgl = 10 N·m."""
        return cls(K=120.0, J_m=10.0, J_l=8.0, Mgl=10.0)

    @property
    def omega(self) -> float:
        """Joint natural frequency ω = √(K/J_l) [rad/s] (eq. 17)."""
        return math.sqrt(self.K / self.J_l)

    def to_dict(self) -> dict[str, float]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> JointParams:
        reject_unknown(data, [f.name for f in fields(cls)], context="[plant]")
        return cls(**data)

    def replace(self, **changes: float) -> JointParams:
        reject_unknown(changes, [f.name for f in fields(self)], context="JointParams.replace")
        return replace(self, **changes)
