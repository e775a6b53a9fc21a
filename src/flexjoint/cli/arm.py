"""``flexjoint arm``: multi-link elastic-joint arms (issue 11).

``flexjoint arm info --robot {planar2,ur5,panda,PATH.urdf,PATH.toml} [--q DEG ...] [--json]``
prints the mass matrix, the gravity torques, the static motor angles that hold the links at
``q`` and the held-motor link mode frequencies at ``q``. Angles on the command line and in the
``*_deg`` keys are in degrees; everything else SI.
"""

from __future__ import annotations

import math
import sys

import numpy as np

from flexjoint.cli._common import EXIT_OK, EXIT_USAGE, emit_json, finite_float, positive_float
from flexjoint.errors import InvalidParameterError

__all__ = ["register"]


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "arm", help="multi-link elastic-joint arms: model information (arm info)",
        description="Multi-link elastic-joint arms (Spong's reduced model) from a built-in "
                    "robot (planar2, ur5, panda), a URDF or a TOML file of per-joint parameters.")
    sub = p.add_subparsers(dest="arm_command", metavar="ARM_COMMAND")
    info = sub.add_parser(
        "info", help="mass matrix, gravity torques, static motor angles and held-motor mode "
                     "frequencies at a pose",
        description="Model information of an elastic-joint arm at the link pose --q: the mass "
                    "matrix M(q) [kg m^2], gravity torques g(q) [N m], the static motor angles "
                    "q + K^-1 g(q) that hold the links at q [deg], and the frequencies [Hz] of "
                    "the links oscillating about that equilibrium with the motors held (sorted).")
    _robot_options(info)
    info.add_argument("--q", nargs="+", type=finite_float, default=None, metavar="DEG",
                      help="link angles in degrees, one per joint (default: all 0)")
    info.add_argument("--json", action="store_true", help="print machine-readable JSON")
    info.set_defaults(handler=_info)
    p.set_defaults(handler=_no_subcommand, _arm_parser=p)


def _robot_options(p) -> None:
    p.add_argument("--robot", default="planar2", metavar="{planar2,ur5,panda,PATH.urdf,PATH.toml}",
                   help="built-in robot, URDF file, or TOML file of per-joint parameters "
                        "(default planar2)")
    p.add_argument("--stiffness", nargs="+", type=positive_float, default=None,
                   metavar="NM_PER_RAD", help="joint stiffness K per joint in N m/rad "
                                              "(overrides the robot's defaults)")
    p.add_argument("--motor-inertia", nargs="+", type=positive_float, default=None,
                   metavar="KGM2", help="motor inertia B reflected to the link side per joint "
                                        "in kg m^2 (overrides the defaults)")


def _no_subcommand(args) -> int:
    args._arm_parser.print_help(sys.stderr)
    return EXIT_USAGE


def _load_arm(args):
    from flexjoint.models.arm import ElasticJointArm

    overrides = {}
    if args.stiffness is not None:
        overrides["K"] = args.stiffness
    if args.motor_inertia is not None:
        overrides["B"] = args.motor_inertia
    try:
        return ElasticJointArm.from_robot(args.robot, **overrides)
    except InvalidParameterError as exc:
        msg = str(exc)
        for key, opt in (("K ", "--stiffness "), ("B ", "--motor-inertia ")):
            if msg.startswith(key) and key.strip() in overrides:
                raise InvalidParameterError(opt + msg[len(key):]) from None
        raise


def _missing_dependency(exc) -> int:
    print(f"flexjoint arm: error: {exc}", file=sys.stderr)
    return EXIT_USAGE


def _info(args) -> int:
    from flexjoint.models.links import MissingDependencyError

    try:
        return _info_impl(args)
    except MissingDependencyError as exc:
        return _missing_dependency(exc)


def _info_impl(args) -> int:
    from flexjoint.analysis.modes import held_motor_modes

    arm = _load_arm(args)
    n = arm.n_joints
    if args.q is None:
        q_deg = np.zeros(n)
    else:
        if len(args.q) != n:
            raise InvalidParameterError(
                f"--q has {len(args.q)} values, expected {n} (one per joint of {arm.name})")
        q_deg = np.array(args.q, dtype=float)
    q = np.radians(q_deg)
    M = arm.links.mass_matrix(q)
    g = arm.gravity(q)
    theta = arm.static_motor_angle(q)
    modes = held_motor_modes(arm, q)
    out = {
        "robot": arm.name,
        "joints": n,
        "q_deg": [float(v) for v in q_deg],
        "mass_matrix": [[float(v) for v in row] for row in M],
        "gravity_torque_Nm": [float(v) for v in g],
        "static_motor_angles_deg": [float(math.degrees(v)) for v in theta],
        "mode_frequencies_hz": [None if not np.isfinite(f) else float(f)
                                for f in modes.frequencies_hz],
        "stiffness_Nm_per_rad": [float(v) for v in arm.K],
        "motor_inertia_kgm2": [float(v) for v in arm.B],
        "stable": modes.stable,
    }
    if args.json:
        emit_json(out)
        return EXIT_OK
    print(f"robot: {arm.name} ({n} joints) at q = "
          + ", ".join(f"{v:g}" for v in q_deg) + " deg")
    print("mass matrix M(q) [kg m^2]:")
    for row in M:
        print("  " + "  ".join(f"{v:12.6g}" for v in row))
    print("gravity torque g(q) [N m]:        " + ", ".join(f"{v:.6g}" for v in g))
    print("static motor angles [deg]:         "
          + ", ".join(f"{math.degrees(v):.6g}" for v in theta))
    freqs = ", ".join("unstable" if f is None else f"{f:.6g}" for f in out["mode_frequencies_hz"])
    print(f"held-motor mode frequencies [Hz]:  {freqs}")
    if not modes.stable:
        print("warning: K + dg/dq is not positive definite at this pose: the links are not "
              "held in a stable equilibrium by the motors", file=sys.stderr)
    return EXIT_OK
