"""flexjoint: vibration-free motion planning and robust tracking control of flexible-joint
manipulators (Guan et al., PSO + fixed-time NTSMC), with extensions beyond the paper.

Layers (imports point downward): foundation (params, errors, _math) -> models (plant,
trajectories, control) -> simulation (simulate) -> analysis (vibration, metrics, optimize)
-> experiments -> presentation (plotting, report, cli).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from flexjoint import errors
from flexjoint._version import __version__
from flexjoint.errors import (
    DeprecatedOptionWarning,
    DoubtfulSettingWarning,
    FlexjointError,
    InvalidParameterError,
    InvalidTypeError,
    SimulationDivergedError,
    UnknownKeywordError,
    UnknownOptionError,
)

if TYPE_CHECKING:   # the names for type checkers and IDEs; at run time they load lazily
    from flexjoint.analysis import metrics
    from flexjoint.analysis.arm_vibration import (
        ArmResidual,
        ClosedLoopModes,
        PathModes,
        closed_loop_modes,
        modal_residual,
        modes_along_path,
        simulated_residual,
    )
    from flexjoint.analysis.modes import HeldMotorModes, held_motor_modes
    from flexjoint.analysis.robustness import (
        ideal_torque,
        peak_ideal_torque,
        plan_transform,
        sensitivity_curve,
    )
    from flexjoint.analysis.vibration import (
        ResidualVibration,
        cubic_residual,
        eq45_literal,
        hotp_residual,
        quintic_zero_times,
        residual_amplitude_coefficients,
        residual_response,
        residual_transform_of,
        residual_vibration,
        simulate_residual,
    )
    from flexjoint.control import Controller, FiniteTimeNTSMC, FixedTimeNTSMC
    from flexjoint.models.arm import ElasticJointArm, perturbed_arm
    from flexjoint.models.disturbance import Disturbance
    from flexjoint.models.links import Planar2Links, SingleLink, URDFLinks
    from flexjoint.models.params import JointParams
    from flexjoint.models.plant import dynamics
    from flexjoint.optimize import HOTPOptimum, PSOResult, optimize_hotp, pso
    from flexjoint.optimize.arm_planners import (
        PLANNERS,
        MinimumDuration,
        minimum_duration,
        plan_flatness,
        plan_quintic,
        plan_time_varying_shaping,
        plan_zvd_multimode,
    )
    from flexjoint.optimize.arm_problem import ArmMove, ArmPlan
    from flexjoint.optimize.arm_pso import plan_hotp_pso, plan_robust_minmax
    from flexjoint.simulation import SimulationResult, simulate
    from flexjoint.studies.montecarlo import MonteCarloConfig, MonteCarloResult, run_montecarlo
    from flexjoint.studies.sampling import sample_parameters
    from flexjoint.trajectories import (
        HOTP,
        Cubic,
        PolynomialTrajectory,
        Trajectory,
        gravity_compensated_motor_angle,
        hotp_monotonic_interval,
        quintic,
    )
    from flexjoint.trajectories.arm_feedforward import ArmMotorReference
    from flexjoint.trajectories.families import FamilyPlan, zero_residual_plan
    from flexjoint.trajectories.flatness import FlatnessTrajectory
    from flexjoint.trajectories.joint_space import JointSpacePlan, joint_plan
    from flexjoint.trajectories.shaping import (
        ShapedTrajectory,
        Shaper,
        Step,
        ei_shaper,
        si_shaper,
        two_hump_ei_shaper,
        zv_shaper,
        zvd_shaper,
    )

#: public name -> module that defines it (imported on first access, PEP 562)
_EXPORTS = {
    "metrics": "flexjoint.analysis.metrics",
    "ArmResidual": "flexjoint.analysis.arm_vibration",
    "ClosedLoopModes": "flexjoint.analysis.arm_vibration",
    "PathModes": "flexjoint.analysis.arm_vibration",
    "closed_loop_modes": "flexjoint.analysis.arm_vibration",
    "modal_residual": "flexjoint.analysis.arm_vibration",
    "modes_along_path": "flexjoint.analysis.arm_vibration",
    "simulated_residual": "flexjoint.analysis.arm_vibration",
    "HeldMotorModes": "flexjoint.analysis.modes",
    "held_motor_modes": "flexjoint.analysis.modes",
    "ideal_torque": "flexjoint.analysis.robustness",
    "peak_ideal_torque": "flexjoint.analysis.robustness",
    "plan_transform": "flexjoint.analysis.robustness",
    "sensitivity_curve": "flexjoint.analysis.robustness",
    "ResidualVibration": "flexjoint.analysis.vibration",
    "cubic_residual": "flexjoint.analysis.vibration",
    "eq45_literal": "flexjoint.analysis.vibration",
    "hotp_residual": "flexjoint.analysis.vibration",
    "quintic_zero_times": "flexjoint.analysis.vibration",
    "residual_amplitude_coefficients": "flexjoint.analysis.vibration",
    "residual_response": "flexjoint.analysis.vibration",
    "residual_transform_of": "flexjoint.analysis.vibration",
    "residual_vibration": "flexjoint.analysis.vibration",
    "simulate_residual": "flexjoint.analysis.vibration",
    "Controller": "flexjoint.control",
    "FiniteTimeNTSMC": "flexjoint.control",
    "FixedTimeNTSMC": "flexjoint.control",
    "DeprecatedOptionWarning": "flexjoint.errors",
    "DoubtfulSettingWarning": "flexjoint.errors",
    "FlexjointError": "flexjoint.errors",
    "InvalidParameterError": "flexjoint.errors",
    "InvalidTypeError": "flexjoint.errors",
    "SimulationDivergedError": "flexjoint.errors",
    "UnknownKeywordError": "flexjoint.errors",
    "UnknownOptionError": "flexjoint.errors",
    "ElasticJointArm": "flexjoint.models.arm",
    "perturbed_arm": "flexjoint.models.arm",
    "Disturbance": "flexjoint.models.disturbance",
    "Planar2Links": "flexjoint.models.links",
    "SingleLink": "flexjoint.models.links",
    "URDFLinks": "flexjoint.models.links",
    "JointParams": "flexjoint.models.params",
    "dynamics": "flexjoint.models.plant",
    "HOTPOptimum": "flexjoint.optimize",
    "PSOResult": "flexjoint.optimize",
    "optimize_hotp": "flexjoint.optimize",
    "pso": "flexjoint.optimize",
    "PLANNERS": "flexjoint.optimize.arm_planners",
    "MinimumDuration": "flexjoint.optimize.arm_planners",
    "minimum_duration": "flexjoint.optimize.arm_planners",
    "plan_flatness": "flexjoint.optimize.arm_planners",
    "plan_quintic": "flexjoint.optimize.arm_planners",
    "plan_time_varying_shaping": "flexjoint.optimize.arm_planners",
    "plan_zvd_multimode": "flexjoint.optimize.arm_planners",
    "ArmMove": "flexjoint.optimize.arm_problem",
    "ArmPlan": "flexjoint.optimize.arm_problem",
    "plan_hotp_pso": "flexjoint.optimize.arm_pso",
    "plan_robust_minmax": "flexjoint.optimize.arm_pso",
    "SimulationResult": "flexjoint.simulation",
    "simulate": "flexjoint.simulation",
    "MonteCarloConfig": "flexjoint.studies.montecarlo",
    "MonteCarloResult": "flexjoint.studies.montecarlo",
    "run_montecarlo": "flexjoint.studies.montecarlo",
    "sample_parameters": "flexjoint.studies.sampling",
    "HOTP": "flexjoint.trajectories",
    "Cubic": "flexjoint.trajectories",
    "PolynomialTrajectory": "flexjoint.trajectories",
    "Trajectory": "flexjoint.trajectories",
    "gravity_compensated_motor_angle": "flexjoint.trajectories",
    "hotp_monotonic_interval": "flexjoint.trajectories",
    "quintic": "flexjoint.trajectories",
    "ArmMotorReference": "flexjoint.trajectories.arm_feedforward",
    "FamilyPlan": "flexjoint.trajectories.families",
    "zero_residual_plan": "flexjoint.trajectories.families",
    "FlatnessTrajectory": "flexjoint.trajectories.flatness",
    "JointSpacePlan": "flexjoint.trajectories.joint_space",
    "joint_plan": "flexjoint.trajectories.joint_space",
    "ShapedTrajectory": "flexjoint.trajectories.shaping",
    "Shaper": "flexjoint.trajectories.shaping",
    "Step": "flexjoint.trajectories.shaping",
    "ei_shaper": "flexjoint.trajectories.shaping",
    "si_shaper": "flexjoint.trajectories.shaping",
    "two_hump_ei_shaper": "flexjoint.trajectories.shaping",
    "zv_shaper": "flexjoint.trajectories.shaping",
    "zvd_shaper": "flexjoint.trajectories.shaping",
}

__all__ = [
    "__version__",
    "errors",
    "FlexjointError",
    "InvalidParameterError",
    "InvalidTypeError",
    "UnknownOptionError",
    "UnknownKeywordError",
    "SimulationDivergedError",
    "DeprecatedOptionWarning",
    "DoubtfulSettingWarning",
    "JointParams",
    "dynamics",
    "Trajectory",
    "PolynomialTrajectory",
    "HOTP",
    "Cubic",
    "quintic",
    "hotp_residual",
    "cubic_residual",
    "residual_amplitude_coefficients",
    "Controller",
    "FixedTimeNTSMC",
    "FiniteTimeNTSMC",
    "Disturbance",
    "simulate",
    "SimulationResult",
    "metrics",
    "HOTPOptimum",
    "PSOResult",
    "optimize_hotp",
    "pso",
    "gravity_compensated_motor_angle",
    "hotp_monotonic_interval",
    "ResidualVibration",
    "eq45_literal",
    "quintic_zero_times",
    "residual_response",
    "residual_transform_of",
    "residual_vibration",
    "simulate_residual",
    "FlatnessTrajectory",
    "Shaper",
    "ShapedTrajectory",
    "Step",
    "zv_shaper",
    "zvd_shaper",
    "ei_shaper",
    "two_hump_ei_shaper",
    "si_shaper",
    "FamilyPlan",
    "zero_residual_plan",
    "plan_transform",
    "sensitivity_curve",
    "ideal_torque",
    "peak_ideal_torque",
    "MonteCarloConfig",
    "MonteCarloResult",
    "run_montecarlo",
    "sample_parameters",
    # multi-link elastic-joint arms (issue 11)
    "Planar2Links",
    "SingleLink",
    "URDFLinks",
    "ElasticJointArm",
    "HeldMotorModes",
    "held_motor_modes",
    "JointSpacePlan",
    "joint_plan",
    "ArmMotorReference",
    # arm modes, residual vibration and PSO arm planners (issue 12)
    "PathModes",
    "modes_along_path",
    "ClosedLoopModes",
    "closed_loop_modes",
    "ArmResidual",
    "simulated_residual",
    "modal_residual",
    "perturbed_arm",
    "plan_hotp_pso",
    "plan_robust_minmax",
    # vibration-free arm planners (issue 12)
    "ArmMove",
    "ArmPlan",
    "PLANNERS",
    "plan_quintic",
    "plan_zvd_multimode",
    "plan_time_varying_shaping",
    "plan_flatness",
    "minimum_duration",
    "MinimumDuration",
]


def __getattr__(name: str):
    """Import a public name's module on first access (keeps ``import flexjoint`` and the CLI's
    start-up light: the arm, optimisation and study modules load only when used)."""
    mod = _EXPORTS.get(name)
    if mod is None:
        raise AttributeError(f"module 'flexjoint' has no attribute {name!r}")
    if name == "metrics":
        value = importlib.import_module(mod)
    else:
        value = getattr(importlib.import_module(mod), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
