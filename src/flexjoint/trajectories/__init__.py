"""Motor/link reference trajectories."""

from flexjoint.trajectories.base import Trajectory
from flexjoint.trajectories.motor import gravity_compensated_motor_angle
from flexjoint.trajectories.polynomial import (
    CUBIC_COEFFICIENTS,
    HOTP,
    Cubic,
    PolynomialTrajectory,
    hotp_coefficients,
    hotp_monotonic_interval,
    quintic,
)

__all__ = [
    "Trajectory",
    "PolynomialTrajectory",
    "HOTP",
    "Cubic",
    "quintic",
    "hotp_coefficients",
    "CUBIC_COEFFICIENTS",
    "hotp_monotonic_interval",
    "gravity_compensated_motor_angle",
]
