"""flexjoint: vibration-free motion planning and robust tracking control of flexible-joint
manipulators (Guan et al., PSO + fixed-time NTSMC), with extensions beyond the paper.

Layers (imports point downward): foundation (params, errors, _math) -> models (plant,
trajectories, control) -> simulation (simulate) -> analysis (vibration, metrics, optimize)
-> experiments -> presentation (plotting, report, cli).
"""

from __future__ import annotations

from flexjoint import errors
from flexjoint._version import __version__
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
from flexjoint.simulation.batch import BatchResult, ParameterSample, simulate_batch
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
    "simulate_batch",
    "sample_parameters",
    "BatchResult",
    "ParameterSample",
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
