"""Motor/link reference trajectories."""

from .base import Trajectory
from .polynomial import (
    CUBIC_COEFFICIENTS,
    HOTP,
    Cubic,
    PolynomialTrajectory,
    hotp_coefficients,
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
]
