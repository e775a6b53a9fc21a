"""Tracking controllers for the motor error system (eq. 5)."""

from flexjoint.control.base import Controller, ControlOutput, phi, tracking_errors
from flexjoint.control.finite_time import FiniteTimeNTSMC
from flexjoint.control.fixed_time import FixedTimeNTSMC, fe1_coefficients

__all__ = [
    "Controller",
    "ControlOutput",
    "FixedTimeNTSMC",
    "FiniteTimeNTSMC",
    "fe1_coefficients",
    "phi",
    "tracking_errors",
]
