"""``flexjoint arm``: multi-link elastic-joint arms (issue 11).

``flexjoint arm info --robot {planar2,ur5,panda,PATH.urdf,PATH.toml} [--q DEG ...] [--json]``
prints the mass matrix, the gravity torques, the static motor angles that hold the links at
``q`` and the held-motor link mode frequencies at ``q``.

``flexjoint arm compare --robot R --start DEG... --goal DEG... [--tf S] [--torque-limit NM...]
[--controller C] [--out DIR] [--json]`` (``C``: the stiffness-robust pd-feedforward, the
default, or fixed-time, finite-time, pd-gravity) runs every vibration-free planner of issue
12 on one move (:func:`flexjoint.experiments.arm_compare.compare_planners`): residual
vibration nominal, at the stiffness-band ends (default K × 0.8, × 1.2) and with the payload
× 1.5, closed and open loop, peak torques, durations, the
sensitivity curve and the MuJoCo replay of the best plan; ``--min-duration`` adds the shortest
duration per planner under the torque limits.

``flexjoint arm track --robot R --start DEG... --goal DEG... [...]`` simulates the closed loop
through :func:`flexjoint.simulate` (the compiled arm backends when they apply) and reports
convergence, residual vibration, peak torques and saturation; ``--check-mujoco`` replays the
applied torque history open loop in the independent MuJoCo model.

``flexjoint arm gains --robot R [--stiffness-band LOW HIGH] [--controller C] [--json]`` reports the
gains of each loop on the arm and the stiffness interval it is stable over
(:func:`flexjoint.optimize.arm_gains.design_gains`).

Poses outside the URDF joint limits are refused unless ``--allow-outside-limits``; UR5/panda
results carry a note that their stiffness and rotor inertia are assumed values.

Angles on the command line and in the ``*_deg`` keys are in degrees; everything else SI.
"""

from __future__ import annotations

import math
import sys

import numpy as np

from flexjoint.cli._common import (
    EXIT_FAILURE,
    EXIT_OK,
    EXIT_USAGE,
    emit_json,
    finite_float,
    option_type,
    output_file,
    positive_float,
)
from flexjoint.errors import InvalidParameterError
from flexjoint.vocabulary import X0_VALUES, library_value

__all__ = ["register"]


def _deg_list(rad) -> str:
    """``(10, 20)``: angles in rad shown in degrees (the CLI's unit), rounded."""
    return "(" + ", ".join(f"{v:.4g}" for v in np.degrees(np.asarray(rad, float))) + ")"


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "arm", help="multi-link elastic-joint arms: model information, closed-loop tracking, "
                    "planner comparison and loop gains (arm info|track|compare|gains)",
        description="Multi-link elastic-joint arms (Spong's reduced model) from a built-in "
                    "robot (planar2, ur5, panda), a URDF or a TOML file of per-joint parameters.")
    sub = p.add_subparsers(dest="arm_command", metavar="ARM_COMMAND")
    info = sub.add_parser(
        "info", help="mass matrix, gravity torques, static motor angles and held-motor mode "
                     "frequencies at a pose",
        description="Model information of an elastic-joint arm at the link pose --q: the mass "
                    "matrix M(q) [kg m^2], gravity torques g(q) [N m], the static motor angles "
                    "q + K^-1 g(q) that hold the links at q [deg], and the frequencies [Hz] of "
                    "the links oscillating about that equilibrium with the motors held (sorted) "
                    "and in the pd-feedforward motor PD loop.")
    _robot_options(info)
    info.add_argument("--q", nargs="+", type=finite_float, default=None, metavar="DEG",
                      help="link angles in degrees, one per joint (default: all 0, moved "
                           "inside the URDF joint limits)")
    info.add_argument("--json", action="store_true", help="print machine-readable JSON")
    info.set_defaults(handler=_guarded(_info_impl))
    _register_track(sub)
    _register_compare(sub)
    _register_gains(sub)
    p.set_defaults(handler=_no_subcommand, _arm_parser=p)


def _robot_options(p) -> None:
    p.add_argument("--robot", default=None, metavar="{planar2,ur5,panda,PATH.urdf,PATH.toml}",
                   help="built-in robot, URDF file, or TOML file of per-joint parameters "
                        "(default planar2)")
    p.add_argument("--stiffness", nargs="+", type=positive_float, default=None,
                   metavar="NM_PER_RAD", help="joint stiffness K per joint in N m/rad "
                                              "(overrides the robot's defaults)")
    p.add_argument("--motor-inertia", nargs="+", type=positive_float, default=None,
                   metavar="KGM2", help="motor inertia B reflected to the link side per joint "
                                        "in kg m^2 (overrides the defaults)")
    p.add_argument("--allow-outside-limits", action="store_true",
                   help="accept poses outside the URDF joint limits (refused by default)")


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
    from flexjoint.models.arm import assumption_note

    table = getattr(args, "arm_table", None) or {}
    args.assumption = assumption_note(args.robot or "planar2", [*overrides, *table])
    try:
        return ElasticJointArm.from_robot(args.robot or "planar2", **overrides)
    except InvalidParameterError as exc:
        msg = str(exc)
        for key, opt in (("K ", "--stiffness "), ("B ", "--motor-inertia ")):
            if msg.startswith(key) and key.strip() in overrides:
                raise InvalidParameterError(opt + msg[len(key):]) from None
        raise


def _assumptions(args, out: dict) -> None:
    """Record (JSON ``assumptions``) that a result rests on assumed robot data."""
    note = getattr(args, "assumption", None)
    out["assumptions"] = [note] if note else []


def _print_assumptions(out: dict) -> None:
    for note in (*(out.get("assumptions") or ()), *(out.get("notes") or ())):
        print(f"note: {note}")


def _missing_dependency(exc, command: str = "arm") -> int:
    print(f"flexjoint {command}: error: {exc}", file=sys.stderr)
    return EXIT_USAGE


def _guarded(impl):
    """``impl(args)`` with a missing optional dependency (pin, mujoco) reported as exit 2."""
    def handler(args) -> int:
        from flexjoint.models.links import MissingDependencyError

        try:
            return impl(args)
        except MissingDependencyError as exc:
            name = f"arm {getattr(args, 'arm_command', '') or ''}".strip()
            return _missing_dependency(exc, name)

    handler.__name__ = impl.__name__.removesuffix("_impl")
    return handler


def _info_impl(args) -> int:
    from flexjoint.analysis.modes import held_motor_modes

    arm = _load_arm(args)
    n = arm.n_joints
    if args.q is None:   # all 0, moved inside the URDF joint limits (panda's joint 4)
        from flexjoint.models.arm import joint_limits

        lim = joint_limits(arm)
        q0 = np.zeros(n) if lim is None else np.clip(np.zeros(n), *lim)
        q_deg = np.degrees(q0)
    else:
        if len(args.q) != n:
            raise InvalidParameterError(
                f"--q has {len(args.q)} values, expected {n} (one per joint of {arm.name})")
        q_deg = np.array(args.q, dtype=float)
    q = np.radians(q_deg)
    _check_limits(args, arm, q, "--q")
    M = _zero_small(arm.links.mass_matrix(q))
    g = _zero_small(arm.gravity(q))
    theta = _zero_small(arm.static_motor_angle(q))
    modes = held_motor_modes(arm, q)
    out = {
        "robot": arm.name,
        "joints": n,
        "q_deg": [float(v) for v in q_deg],
        "mass_matrix": [[float(v) for v in row] for row in M],
        "gravity_torque_Nm": [float(v) for v in g],
        "static_motor_angles_deg": [float(math.degrees(v)) for v in theta],
        "held_motor_mode_frequencies_hz": [None if not np.isfinite(f) else float(f)
                                           for f in modes.frequencies_hz],
        "stiffness_Nm_per_rad": [float(v) for v in arm.K],
        "motor_inertia_kgm2": [float(v) for v in arm.B],
        "stable": modes.stable,
        "loop_gains": _loop_gains_json(arm),
    }
    if modes.stable:
        from flexjoint.analysis.arm_vibration import loop_link_modes

        lf, lz = loop_link_modes(arm, q, "pd-feedforward")
        out["loop"] = "pd-feedforward"   # the link modes in its motor PD loop
        out["loop_mode_frequencies_hz"] = [float(v) for v in lf]
        out["loop_mode_damping_ratio"] = [float(v) for v in _zero_small(lz, 1.0)]
    _assumptions(args, out)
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
    freqs = ", ".join("unstable" if f is None else f"{f:.6g}"
                      for f in out["held_motor_mode_frequencies_hz"])
    print(f"held-motor mode frequencies [Hz]:  {freqs}")
    if "loop_mode_frequencies_hz" in out:
        print("link modes in the pd-feedforward loop [Hz]: "
              + ", ".join(f"{f:.6g}" for f in out["loop_mode_frequencies_hz"])
              + " (damping ratios "
              + ", ".join(f"{z:.3g}" for z in out["loop_mode_damping_ratio"])
              + ")")
    pd = out["loop_gains"]["pd-feedforward"]
    print("pd-feedforward motor PD gains:      kp [N m/rad] "
          + ", ".join(f"{v:.4g}" for v in pd["kp_Nm_per_rad"]) + "; kd [N m s/rad] "
          + ", ".join(f"{v:.4g}" for v in pd["kd_Nms_per_rad"]))
    ft = out["loop_gains"]["fixed-time"]
    print("fixed-time NTSMC gains (every joint): "
          + ", ".join(f"{k} = {v}" for k, v in ft.items()))
    _print_assumptions(out)
    if not modes.stable:
        print("warning: K + dg/dq is not positive definite at this pose: the links are not "
              "held in a stable equilibrium by the motors", file=sys.stderr)
    return EXIT_OK


def _zero_small(values, scale=None, rel: float = 1e-12) -> np.ndarray:
    """``values`` with entries below ``rel`` times their scale (default: the largest
    magnitude) set to 0: rounding residue such as 1.7e-30 N m prints as 0."""
    arr = np.array(values, dtype=float)
    finite = np.isfinite(arr)
    if scale is None:
        scale = float(np.abs(arr[finite]).max()) if finite.any() else 0.0
    arr[finite & (np.abs(arr) <= rel * scale)] = 0.0
    return arr


def _loop_gains_json(arm) -> dict:
    """The loop gains ``arm track``/``arm compare`` use on this arm, per controller."""
    import warnings

    import flexjoint as fj
    from flexjoint.control.pd_feedforward import MotorPDFeedforward

    pd = MotorPDFeedforward.for_arm(arm)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")   # the paper's gains' doubtful-setting warning
        law = fj.FixedTimeNTSMC(xi=0.35)
    ft = {k: (float(v) if isinstance(v, (int, float)) else v) for k, v in law.gains().items()}
    ft["sample_time_s"] = float(getattr(law, "sample_time", 0.0))
    return {"pd-feedforward": {"kp_Nm_per_rad": [float(v) for v in pd.kp],
                               "kd_Nms_per_rad": [float(v) for v in pd.kd],
                               "sample_time_s": float(getattr(pd, "sample_time", 0.0))},
            "fixed-time": ft}


# ------------------------------------------------------------------------------ arm track
_PLANS = ("flat9", "quintic", "hotp", "cubic")
_FEEDFORWARD = ("exact", "static", "none")
_CONTROLLERS = ("fixed-time", "finite-time", "pd-gravity", "pd-feedforward")
#: default loop of arm track/compare: the one measured stable over K x [0.8, 1.2] on every
#: shipped arm (docs/arms.md, "The default loop")
DEFAULT_CONTROLLER = "pd-feedforward"
_X0 = X0_VALUES
_TRACK_KEYS = ("robot", "start_deg", "goal_deg", "tf", "plan", "feedforward", "controller",
               "torque_limit", "damping", "duration", "x0")


def _choice(options):
    def conv(text: str) -> str:
        v = text.strip().lower()
        if v not in options:
            import argparse

            raise argparse.ArgumentTypeError(
                f"invalid choice {text!r} (choose from {', '.join(options)})")
        return v
    return conv


def _move_options(p, *, tf_help: str, goal_required: bool = True) -> None:
    """``--start``, ``--goal`` (degrees, one per joint) and ``--tf`` of a joint-space move."""
    p.add_argument("--start", nargs="+", type=option_type("--start"), default=None,
                   metavar="DEG",
                   help="start link angles in degrees, one per joint (default: all 0)")
    goal = p.add_argument("--goal", nargs="+", type=option_type("--goal"), default=None,
                          metavar="DEG",
                          help="goal link angles in degrees, one per joint (required; or "
                               "goal_deg in --config)")
    if goal_required:               # shown as required; --config may give it instead
        goal.required = True
        p.set_defaults(_required_unless_config=(goal,))
    else:
        goal.help = ("goal link angles in degrees, one per joint (default: +30 deg on every "
                     "joint from the start, inside the joint limits)")
    from flexjoint.cli._common import add_concept

    add_concept(p, "tf", help=tf_help, metavar="S")   # the one range of every --tf


def _register_track(sub) -> None:
    t = sub.add_parser(
        "track", help="closed-loop tracking of a joint-space move (motor PD + feed-forward, "
                      "per-joint NTSMC or PD + gravity) with metrics",
        description="Simulate the elastic-joint arm tracking a rest-to-rest joint-space plan "
                    "from --start to --goal (degrees) with the motor PD + the plan's "
                    "nominal feed-forward torque (pd-feedforward, the default), the per-joint "
                    "fixed-time or finite-time NTSMC on the motor side, or PD + gravity "
                    "compensation (pd-gravity, Tomei 1991). --feedforward selects the motor "
                    "reference: exact (flatness: q_d + K^-1(M q_d'' + c + g)), static "
                    "(eq. 18: q_d + K^-1 g(q_d)) or none (q_d). Torque limits saturate the "
                    "plant and are reported.")
    _robot_options(t)
    _move_options(t, tf_help="plan duration in s (default 1.5)")
    t.add_argument("--plan", type=_choice(_PLANS), default=None, metavar="{" + ",".join(_PLANS)
                   + "}", help="plan family per joint (default flat9: zero derivatives 1-4 at "
                               "both ends, as the exact feed-forward needs)")
    t.add_argument("--feedforward", type=_choice(_FEEDFORWARD), default=None,
                   metavar="{exact,static,none}", help="motor reference (default exact)")
    t.add_argument("--controller", type=_choice(_CONTROLLERS), default=None,
                   metavar="{" + ",".join(_CONTROLLERS) + "}",
                   help="control law per joint (default pd-feedforward: motor PD + the plan's "
                        "nominal feed-forward torque, stable over the stiffness band; "
                        "fixed-time: the paper's NTSMC, diverges a few per cent below the "
                        "model's stiffness on planar2, docs/arms.md)")
    t.add_argument("--torque-limit", nargs="+", type=positive_float, default=None,
                   metavar="NM", help="motor torque limit per joint in N m (one value: all "
                                      "joints; default: the robot's, planar2 none)")
    t.add_argument("--damping", nargs="+", type=finite_float, default=None, metavar="NMS",
                   help="joint (spring) damping D per joint in N m s/rad (default 0; the "
                        "exact feed-forward needs 0)")
    t.add_argument("--sample-time", type=option_type("--sample-time"), default=None,
                   metavar="S",
                   help="sample time of the digital controller in s (zero-order hold; default "
                        "5e-4 = 2 kHz; 0 = the continuous loop)")
    t.add_argument("--duration", type=positive_float, default=None, metavar="S",
                   help="simulated time in s (default tf + 1.5)")
    from flexjoint.cli._common import add_concept

    add_concept(t, "x0", help="initial state: rest-at-zero (default: the links at rest at 0, "
                              "held by the motors; with the default --start the state of "
                              "on-reference) or on-reference (at rest on the plan's start)")
    t.add_argument("--check-mujoco", action="store_true",
                   help="replay the applied torque history open loop in the MuJoCo model of "
                        "the arm and report the largest angle difference")
    t.add_argument("--plot", metavar="FILE", default=None,
                   type=output_file(".png", ".svg", ".pdf"),
                   help="write joint angles, link deflections and torques to FILE "
                        "(.png/.svg/.pdf)")
    t.add_argument("--save", metavar="FILE", default=None, type=output_file(".npz", ".json"),
                   help="write the time histories to FILE (.npz or .json)")
    t.add_argument("--animate", metavar="FILE.gif|FILE.mp4", default=None,
                   type=output_file(".gif", ".mp4"),
                   help="write a stick-figure animation (planar two-link arms; deflection "
                        "exaggerated x5) to FILE: .gif (Pillow) or .mp4 (needs 'pip install "
                        "imageio-ffmpeg')")
    t.add_argument("--config", metavar="FILE.toml", default=None,
                   help="read options from a TOML file (keys: " + ", ".join(_TRACK_KEYS)
                        + "; per-joint arm parameters in an [arm] table as in docs/arms.md); "
                          "explicit options win")
    t.add_argument("--json", action="store_true", help="print machine-readable JSON")
    _budget_options(t)
    t.set_defaults(handler=_guarded(_track_impl))


def _budget_options(p) -> None:
    """``--max-steps``/``--max-memory`` (the one budget of every command)."""
    from flexjoint.cli._common import add_budget_options

    add_budget_options(p)


def _arm_budget(args, n: int, *, runs: int, t_span: float, dt: float, fix: str) -> None:
    """Refuse (exit 2) before simulating beyond --max-steps/--max-memory (the one estimator,
    :func:`flexjoint.studies.budget.estimate_runs`)."""
    from flexjoint.cli._common import check_budget
    from flexjoint.studies.budget import ARM_STEP_BYTES_PER_JOINT, arm_step_cost_s, estimate_runs

    est = estimate_runs(runs=runs, t_span_s=t_span, dt_s=dt,
                        bytes_per_step=ARM_STEP_BYTES_PER_JOINT * n,
                        step_cost_s=arm_step_cost_s(n))
    check_budget(args, estimate=est, fix=fix)


def _apply_arm_config(args, keys, list_keys, dest=None) -> None:
    """Fill the options not given on the command line from ``--config FILE.toml`` (flag >
    file > default) and keep its ``[arm]`` table in ``args.arm_table``; ``keys`` are the
    file's allowed keys, ``list_keys`` those that take one value per joint/planner."""
    from pathlib import Path

    from flexjoint.errors import reject_unknown
    args.arm_table = None
    if args.config is None:
        return
    from flexjoint._io import read_toml

    path = Path(args.config)
    data = read_toml(path, "--config")
    reject_unknown(data, (*keys, "arm"), context=f"--config {str(path)!r}")
    dest = {"start_deg": "start", "goal_deg": "goal", **(dest or {})}
    for key, value in data.items():
        if key == "arm":
            continue
        attr = dest.get(key, key)
        value = _config_value(path, key, value, key in list_keys)
        if getattr(args, attr, None) is None:   # an explicit option always wins
            setattr(args, attr, value)
    arm = data.get("arm")
    if arm is not None and not isinstance(arm, dict):
        raise InvalidParameterError(f"--config {str(path)!r}: [arm] must be a table")
    args.arm_table = arm


#: type of each --config key: "num" finite number, "pos" number > 0, "int" integer >= 0,
#: "str" string; list keys take one such value or a list of them
_CONFIG_TYPES = {"robot": "str", "start_deg": "num", "goal_deg": "num", "tf": "pos",
                 "plan": "str", "feedforward": "str", "controller": "str", "torque_limit": "pos",
                 "damping": "num", "duration": "pos", "x0": "str",
                 "seed": "int", "settle": "pos", "stiffness_band": "pos",
                 "payload_scale": "pos"}
_CONFIG_CHOICES = {"plan": _PLANS, "feedforward": _FEEDFORWARD, "controller": _CONTROLLERS,
                   "x0": _X0}
_CONFIG_PAIRS = ("stiffness_band",)
_TYPE_WORDS = {"num": "a finite number", "pos": "a number > 0", "int": "an integer >= 0",
               "str": "a string"}


def _config_value(path, key: str, value, is_list: bool):
    """One ``--config`` value checked against its type (no coercion: ``true``, ``"1.5"`` are
    refused where a number is meant) and returned in the form argparse would give."""
    kind = _CONFIG_TYPES.get(key, "str")
    where = f"--config {str(path)!r}: {key}"
    pair = key in _CONFIG_PAIRS
    items = value if isinstance(value, list) else [value]
    if isinstance(value, list) and not (is_list or pair):
        raise InvalidParameterError(f"{where} must be {_TYPE_WORDS[kind]}, got the list "
                                    f"{value!r}")
    if pair and len(items) != 2:
        raise InvalidParameterError(f"{where} must be a list of two numbers [LOW, HIGH], got "
                                    f"{value!r}")
    if is_list and not items:
        raise InvalidParameterError(f"{where} must not be empty")
    for v in items:
        ok = {"str": isinstance(v, str),
              "int": isinstance(v, int) and not isinstance(v, bool) and v >= 0,
              "num": isinstance(v, (int, float)) and not isinstance(v, bool)
              and math.isfinite(v),
              "pos": isinstance(v, (int, float)) and not isinstance(v, bool)
              and math.isfinite(v) and v > 0}[kind]
        if not ok:
            many = " (each value)" if isinstance(value, list) else ""
            raise InvalidParameterError(f"{where}{many} must be {_TYPE_WORDS[kind]}, got "
                                        f"{v!r}")
        if (key in _CONFIG_CHOICES and not (key == "plan" and is_list)
                and v.strip().lower() not in _CONFIG_CHOICES[key]):
            raise InvalidParameterError(f"{where} = {v!r} is not one of "
                                        f"{', '.join(_CONFIG_CHOICES[key])}")
    if kind == "str" and key in _CONFIG_CHOICES and not is_list:
        items = [v.strip().lower() for v in items]
    if kind in ("num", "pos"):
        items = [float(v) for v in items]
    return items if (is_list or pair) else items[0]


def _apply_track_config(args) -> None:
    _apply_arm_config(args, _TRACK_KEYS, ("start_deg", "goal_deg", "torque_limit", "damping"))


def _joint_values(option: str, values, n: int, robot: str) -> np.ndarray:
    arr = np.asarray(values, dtype=float).reshape(-1)
    if arr.size == 1 and n > 1 and option in ("--torque-limit", "--damping"):
        arr = np.full(n, arr[0])
    if arr.size != n:
        raise InvalidParameterError(
            f"{option} has {arr.size} values, expected {n} (one per joint of {robot})")
    return arr


def _arm_and_move(args, arm):
    """``(arm, start, goal)``: the arm with the ``[arm]`` table of ``--config`` applied, and
    ``--start``/``--goal`` in radians (one per joint; ``--goal`` required)."""
    if args.arm_table:
        from flexjoint.errors import reject_unknown
        from flexjoint.models.arm import PER_JOINT_OPTIONS

        reject_unknown(args.arm_table, PER_JOINT_OPTIONS, context="--config [arm]")
        arm = type(arm)._assemble(arm.links, {k: getattr(arm, k) for k in
                                              ("K", "B", "D", "D_l", "F_m", "torque_limit")},
                                  dict(args.arm_table), name=arm.name)
    n = arm.n_joints
    if args.goal is None:
        raise InvalidParameterError(f"--goal is required: give {n} angles in degrees (one per "
                                    f"joint of {arm.name})")
    goal = np.radians(_joint_values("--goal", args.goal, n, arm.name))
    start = (np.zeros(n) if args.start is None
             else np.radians(_joint_values("--start", args.start, n, arm.name)))
    _check_limits(args, arm, start, "--start" + (" (default all 0)" if args.start is None
                                                  else ""))
    _check_limits(args, arm, goal, "--goal")
    return arm, start, goal


def _reference_velocity_jump(arm, plan, ff: str):
    """Largest jump of the exact motor reference's velocity at the plan's ends [rad/s], or
    ``None`` if it is continuous there (to 1e-9 rad/s) or ``ff`` is not exact."""
    if ff != "exact":
        return None
    from flexjoint.trajectories.arm_feedforward import ArmMotorReference

    ref = ArmMotorReference(arm, plan, "exact")
    eps = 1e-9 * max(plan.t_f, 1.0)
    worst = 0.0
    for t in (0.0, plan.t_f):
        a = ref.evaluate(np.array([t - eps]), 1)[1][0]
        b = ref.evaluate(np.array([t + eps]), 1)[1][0]
        worst = max(worst, float(np.max(np.abs(b - a))))
    return worst if worst > 1e-9 else None


def _check_limits(args, arm, q, option: str) -> None:
    """A pose outside the URDF joint limits is refused unless --allow-outside-limits."""
    if getattr(args, "allow_outside_limits", False):
        return
    from flexjoint.models.arm import check_joint_limits

    opt, _, rest = option.partition(" ")
    try:
        check_joint_limits(arm, q, name=opt, degrees=True,
                           hint="pass a pose inside them or --allow-outside-limits")
    except InvalidParameterError as exc:
        if rest:
            msg = str(exc)
            head, _, tail = msg.partition(" is outside")
            raise InvalidParameterError(f"{head} {rest} is outside{tail}") from None
        raise


def _replay_open_loop(plant, t, tau, x0, torque, held: bool):
    """The recorded torque replayed open loop on flexjoint's own plant (scipy DOP853, rtol =
    atol = 1e-10), states at ``t`` ``(m, 4n)``, or None if the integration fails. A held
    (sampled) torque is constant between consecutive ``t``: each interval is integrated on its
    own, so no step straddles a torque jump (one pass over the record would reject a step at
    every jump: ~12x the right-hand sides for the same answer)."""
    from scipy.integrate import solve_ivp

    if not held:
        sol = solve_ivp(lambda tt, xx: plant.dynamics(tt, xx, torque(tt)), (t[0], t[-1]), x0,
                        method="DOP853", rtol=1e-10, atol=1e-10, t_eval=t, max_step=1e-2)
        return sol.y.T if sol.success else None
    xs = np.empty((t.size, np.size(x0)))
    xs[0] = x0
    for k in range(t.size - 1):
        u = tau[k].copy()
        h = float(t[k + 1] - t[k])
        sol = solve_ivp(lambda tt, xx, u=u: plant.dynamics(tt, xx, u), (t[k], t[k + 1]),
                        xs[k], method="DOP853", rtol=1e-10, atol=1e-10, first_step=h)
        if not sol.success:
            return None
        xs[k + 1] = sol.y[:, -1]
    return xs


def _track_impl(args) -> int:
    import time

    from flexjoint.trajectories.joint_space import joint_plan

    t_start = time.perf_counter()
    if getattr(args, "animate", None):
        from flexjoint.presentation.animation import check_target

        check_target(args.animate)
    _apply_track_config(args)
    arm = _load_arm(args)
    if getattr(args, "animate", None) and not hasattr(arm.links, "l2"):
        raise InvalidParameterError(
            f"--animate draws planar two-link arms (planar2); {arm.name} is not one")
    arm, start, goal = _arm_and_move(args, arm)
    n = arm.n_joints
    changes = {}
    if args.torque_limit is not None:
        changes["torque_limit"] = _joint_values("--torque-limit", args.torque_limit, n, arm.name)
    if args.damping is not None:
        d = _joint_values("--damping", args.damping, n, arm.name)
        if np.any(d < 0):
            raise InvalidParameterError(f"--damping must be >= 0 N m s/rad, got {d.tolist()}")
        changes["D"] = d
    plant = arm.replace(**changes) if changes else arm
    tf = 1.5 if args.tf is None else float(args.tf)
    duration = tf + 1.5 if args.duration is None else float(args.duration)
    if duration <= tf:
        raise InvalidParameterError(
            f"--duration must be > --tf (the residual vibration is measured after t_f), got "
            f"{duration!r} s <= {tf!r} s")
    family = args.plan or "flat9"
    ff = args.feedforward or "exact"
    if ff == "exact" and np.any(plant.D != 0):
        raise InvalidParameterError(
            "--feedforward exact needs --damping 0 (with joint damping the deflection "
            "follows a filter); use --feedforward static")
    kind = args.controller or DEFAULT_CONTROLLER
    _arm_budget(args, n, runs=1, t_span=duration,
                dt=1e-4 if (kind == "finite-time" or args.check_mujoco) else 1e-3,
                fix="shorten --duration/--tf")
    from flexjoint.analysis.arm_tracking import track_arm
    from flexjoint.simulation.problem import nyquist_note

    note = nyquist_note(plant, 5e-4 if args.sample_time is None else args.sample_time, start)
    if note:
        print(f"flexjoint arm track: note: {note}", file=sys.stderr)
    from flexjoint.cli._compile_notice import compile_notice

    if args.x0 is None and np.any(np.asarray(start) != 0.0):
        print("flexjoint arm track: note: the arm starts at rest at 0 deg (--x0 rest-at-zero, "
              f"the default), not at --start {_deg_list(start)} deg; pass --x0 on-reference "
              "to start it at rest on the plan's start", file=sys.stderr)
    compile_notice("arm track")
    res, metrics = track_arm(plant, goal, start=start, tf=tf, plan=family, feedforward=ff,
                             controller=kind, duration=duration,
                             x0=library_value("x0", args.x0 or "rest-at-zero"),
                             dt=1e-4 if (kind == "finite-time" or args.check_mujoco) else 1e-3,
                             sample_time=5e-4 if args.sample_time is None else args.sample_time)
    t = res.t
    x = res.x
    q = x[:, :n]
    tau = plant.clip_torque(res.per_joint("tau"))
    plan = joint_plan(family, start, goal, tf)
    conv = metrics["convergence_time_s"]
    resid = metrics["residual_vibration_rad"]
    saturated = metrics["saturated"]
    out = {
        "robot": arm.name,
        "joints": n,
        "controller": kind,
        "feedforward": ff,
        "plan": family,
        "tf_s": tf,
        "duration_s": duration,
        "convergence_time_s": conv,
        "residual_vibration_rad": resid,
        "peak_motor_torque_Nm": metrics["peak_motor_torque_Nm"],
        "saturated": saturated,
        "solver": metrics["solver"],
        "sample_time_s": metrics["sample_time_s"],
        "success": metrics["success"],
        "status": metrics["status"],
        "message": metrics["message"],
        "fallback": metrics["fallback"],
    }
    _assumptions(args, out)
    jump = _reference_velocity_jump(plant, plan, ff)
    out["notes"] = []
    if jump is not None:
        out["notes"].append(
            f"the {family} plan's jerk is not zero at its ends, so the exact motor reference's "
            f"velocity jumps there (by up to {jump:.3g} rad/s), which no finite motor torque "
            "follows: the feed-forward is exact only inside the move; --plan flat9 has zero "
            "derivatives 1-4 at both ends")
    if args.check_mujoco and metrics["success"]:
        from flexjoint.models.mujoco_model import build_mujoco_model, replay_torque

        mj = build_mujoco_model(plant, timestep=float(t[1] - t[0]))

        held = bool(out.get("sample_time_s"))

        def torque(tt):
            if held:   # a sampled controller: the recorded torque is held between samples
                k = max(int(np.searchsorted(t, tt, side="right")) - 1, 0)
                return tau[k].copy()
            return np.array([np.interp(tt, t, tau[:, j]) for j in range(n)])

        _tm, xm = replay_torque(mj, x[0], torque, float(t[-1]), t_out=t,
                                torque_limit=plant.torque_limit)
        cols = np.r_[0:n, 2 * n:3 * n]
        diff = np.abs(xm[:, cols] - x[:, cols]).max(axis=1)
        out["mujoco_max_abs_diff_rad"] = float(diff.max())
        out["mujoco_max_abs_diff_until_tf_rad"] = float(diff[t <= tf].max())
        # the same torque replayed open loop on flexjoint's own plant: an arm held against
        # gravity by a fixed torque history is unstable, so any replay drifts from the
        # closed-loop record; this is the size of that drift (MuJoCo cannot do better)
        xr = _replay_open_loop(plant, t, tau, x[0], torque, held)
        own = np.abs(xr[:, cols] - x[:, cols]).max(axis=1) if xr is not None else diff * np.nan
        out["open_loop_replay_max_abs_diff_rad"] = float(np.max(own))
        out["mujoco_vs_open_loop_replay_max_abs_diff_rad"] = float(
            np.abs(xm[:, cols] - xr[:, cols]).max()) if xr is not None else None
    if args.plot:
        from flexjoint.presentation.plotting.arms import arm_result_figure
        from flexjoint.presentation.plotting.beyond import save_figure

        fig = arm_result_figure(t, q, plan.evaluate(t, 0)[0], x[:, 2 * n:3 * n] - q, tau,
                                title=f"{arm.name}: {kind}, {ff} feed-forward, {family} plan "
                                      f"in {tf:g} s")
        save_figure(fig, args.plot)
        out["plot"] = str(args.plot)
    if args.save:
        res.save(args.save)
        out["save"] = str(args.save)
    if getattr(args, "animate", None):
        from flexjoint.presentation.animation import animate_arm

        out["animation"] = str(animate_arm(
            t, q, x[:, 2 * n:3 * n], plan.evaluate(t, 0)[0], (arm.links.l1, arm.links.l2),
            args.animate, title=f"{arm.name}: {kind}, {ff} feed-forward"))
    out["wall_s"] = time.perf_counter() - t_start
    code = EXIT_OK if metrics["success"] else EXIT_FAILURE
    if args.json:
        emit_json(out)
        return code
    print(f"robot: {arm.name} ({n} joints), {kind}, {ff} feed-forward, {family} plan, "
          f"t_f = {tf:g} s, {duration:g} s simulated ({out['solver']}, controller "
          + (f"sampled every {out['sample_time_s']:g} s)" if out["sample_time_s"]
             else "continuous)"))
    if metrics["fallback"]:
        print(f"integrator fallback: {metrics['fallback']}")
    if not metrics["success"]:
        print(f"status: {metrics['status']}: {metrics['message']}")
    print("convergence time |e1| < 1e-3 rad [s]: "
          + ", ".join("never" if c is None else f"{c:.4g}" for c in conv))
    print("residual vibration after t_f [rad]:  "
          + (f"{resid:.4g}" if resid is not None else metrics["status"]))
    print("peak motor torque [N m]:              "
          + ", ".join(f"{v:.4g}" for v in out["peak_motor_torque_Nm"])
          + ("  (saturated)" if saturated else ""))
    if "mujoco_max_abs_diff_rad" in out:
        print(f"MuJoCo open-loop replay, max |angle difference| [rad]: "
              f"{out['mujoco_max_abs_diff_rad']:.3g} (until t_f: "
              f"{out['mujoco_max_abs_diff_until_tf_rad']:.3g}; flexjoint's own open-loop replay "
              f"drifts by {out['open_loop_replay_max_abs_diff_rad']:.3g})")
    _print_assumptions(out)
    print(f"wall time [s]: {out['wall_s']:.2f}")
    return code


# ---------------------------------------------------------------------------- arm compare
_COMPARE_CONTROLLERS = ("fixed-time", "finite-time", "pd-gravity", "pd-feedforward")
_COMPARE_KEYS = ("robot", "start_deg", "goal_deg", "tf", "controller", "torque_limit",
                 "plan", "seed", "settle", "stiffness_band", "payload_scale")


def _register_compare(sub) -> None:
    from flexjoint.experiments.arm_compare import DEFAULT_PLANNERS

    c = sub.add_parser(
        "compare", help="every vibration-free planner on one move: residual vibration nominal "
                        "and off-nominal, torques, durations",
        description="Plan one rest-to-rest move of an elastic-joint arm with every planner ("
                    + ", ".join(DEFAULT_PLANNERS) + ") and judge each plan by simulation: "
                    "residual vibration after the plan [rad] on the nominal arm, with the "
                    "joint stiffness at the --stiffness-band ends (default x0.8, x1.2) and the "
                    "payload x --payload-scale (default 1.5), in closed loop with "
                    "--controller and open loop (the nominal feed-forward torque replayed); "
                    "peak motor torque per joint; duration. Writes the sensitivity curve "
                    "(residual vs stiffness scale) and the MuJoCo replay of the best plan with "
                    "--out. Angles in degrees.")
    _robot_options(c)
    _move_options(c, tf_help="duration of the move in s (default 1.5; the shaped plans fit "
                             "inside it)")
    c.add_argument("--torque-limit", nargs="+", type=positive_float, default=None,
                   metavar="NM", help="motor torque limit per joint in N m (one value: all "
                                      "joints), the constraint of --min-duration (default: 90 "
                                      "%% of the quintic's peak torque at tf = 1.5 s)")
    c.add_argument("--controller", type=_choice(_COMPARE_CONTROLLERS), default=None,
                   metavar="{" + ",".join(_COMPARE_CONTROLLERS) + "}",
                   help="closed-loop control law per joint (default pd-feedforward: "
                        "collocated motor PD + the plan's nominal feed-forward torque, robust "
                        "to the joint stiffness; fixed-time: the paper's NTSMC)")
    c.add_argument("--plan", dest="planners", nargs="+", default=None, metavar="NAME",
                   help="planners to run (default all: " + ", ".join(DEFAULT_PLANNERS) + ")")
    c.add_argument("--settle", type=positive_float, default=None, metavar="S",
                   help="residual measurement window after the plan in s (default 1.5)")
    c.add_argument("--stiffness-band", nargs=2, type=positive_float, default=None,
                   metavar=("LOW", "HIGH"), help="relative stiffness scales of the robustness "
                                                 "cases (default 0.8 1.2)")
    c.add_argument("--payload-scale", type=positive_float, default=None, metavar="X",
                   help="payload mass scale of the payload case (default 1.5)")
    c.add_argument("--seed", type=int, default=None, metavar="N",
                   help="seed of the PSO planners (default 0)")
    c.add_argument("--sensitivity", nargs="+", type=positive_float, default=None,
                   metavar="SCALE", help="stiffness scales of the sensitivity curve (default "
                                         "0.7 to 1.3 in steps of 0.05)")
    c.add_argument("--sample-time", type=option_type("--sample-time"), default=None,
                   metavar="S",
                   help="sample time of the closed-loop controllers in s (zero-order hold; "
                        "default 5e-4 = 2 kHz; 0 = the continuous loop)")
    c.add_argument("--dt", type=option_type("--dt"), default=None, metavar="S",
                   help="output spacing and fixed step of the simulations in s (default 1e-3, "
                        "finite-time 1e-4; UR5's shaped plans need 1e-4)")
    c.add_argument("--min-duration", action="store_true",
                   help="also find the shortest duration per planner with residual <= 1e-3 "
                        "rad under the torque limits (bisection on tf, verdict by simulation)")
    c.add_argument("--quick", action="store_true",
                   help="a faster, coarser run: hotp-pso with 12 particles x 20 iterations "
                        "(default 24 x 40), polish 60 and closed-loop refinement 10 "
                        "evaluations (200, 30); robust-minmax 8 x 8 (16 x 12), polish 20 "
                        "(60), refinement 10 (30); the dense band check on 11 stiffness "
                        "points (41; its line then says it is no band claim); sensitivity "
                        "curve 0.7 to 1.3 in steps of 0.1 unless --sensitivity; everything "
                        "else unchanged (docs/arms.md)")
    c.add_argument("--no-open-loop", action="store_true",
                   help="skip the open-loop replays (faster)")
    c.add_argument("--no-mujoco", action="store_true",
                   help="skip the MuJoCo replay of the best plan")
    c.add_argument("--out", type=out_path_type(), default=None, metavar="DIR",
                   help="write compare.json and sensitivity.png into DIR (an owned folder)")
    c.add_argument("--config", metavar="FILE.toml", default=None,
                   help="read options from a TOML file (keys: " + ", ".join(_COMPARE_KEYS)
                        + "; per-joint arm parameters in an [arm] table); explicit options win")
    c.add_argument("--json", action="store_true", help="print machine-readable JSON")
    _budget_options(c)
    c.set_defaults(handler=_guarded(_compare_impl))


def _register_gains(sub) -> None:
    g = sub.add_parser(
        "gains", help="loop gains designed from the arm and the joint-stiffness interval "
                      "they are stable over",
        description="For each controller (default both: pd-feedforward and fixed-time) the "
                    "gains chosen for the arm and the interval of true joint-stiffness scales "
                    "(the controller keeps the model's K) over which the loop is stable "
                    "along the move --start -> --goal: pd-feedforward by its linearisation "
                    "at poses along the move, fixed-time by simulation (bisection), choosing "
                    "the slowest T_s whose interval holds --stiffness-band; both band ends "
                    "confirmed by simulation. Angles in degrees.")
    _robot_options(g)
    _move_options(g, tf_help="duration of the move in s (default 1.5)", goal_required=False)
    g.add_argument("--stiffness-band", dest="band", nargs=2, type=positive_float, default=None,
                   metavar=("LOW", "HIGH"), help="stiffness scales the loop must be stable "
                                                 "over (default 0.8 1.2)")
    g.add_argument("--controller", type=_choice(("pd-feedforward", "fixed-time")),
                   default=None, metavar="{pd-feedforward,fixed-time}",
                   help="design for one controller only (default: both)")
    g.add_argument("--json", action="store_true", help="print machine-readable JSON")
    g.set_defaults(handler=_guarded(_gains_impl), config=None)


def _gains_impl(args) -> int:
    import time

    from flexjoint.optimize.arm_gains import design_gains
    from flexjoint.optimize.arm_problem import ArmMove

    t_start = time.perf_counter()
    args.arm_table = None
    arm = _load_arm(args)
    n = arm.n_joints
    if args.goal is None:   # default move: +30 deg on every joint from the start, in limits
        from flexjoint.models.arm import joint_limits

        s = (np.zeros(n) if args.start is None
             else np.radians(_joint_values("--start", args.start, n, arm.name)))
        g = s + np.radians(30.0)
        lim = joint_limits(arm)
        if lim is not None:
            g = np.clip(g, *lim)
        args.goal = np.degrees(g).tolist()
    arm, start, goal = _arm_and_move(args, arm)
    band = (0.8, 1.2) if args.band is None else tuple(args.band)
    if not band[0] <= 1.0 <= band[1]:
        raise InvalidParameterError(f"--stiffness-band must be LOW <= 1 <= HIGH, got {list(band)}")
    try:
        move = ArmMove(arm.replace(torque_limit=np.inf), start, goal,
                       t_f=1.5 if args.tf is None else float(args.tf))
    except InvalidParameterError as exc:
        raise InvalidParameterError(_cli_names(str(exc))) from None
    ctrls = (args.controller,) if args.controller else ("pd-feedforward", "fixed-time")
    search = (min(0.1, band[0] / 2.0), max(3.0, band[1] * 2.0))
    designs = [design_gains(move, c, band=band, search_range=search) for c in ctrls]
    out = {"robot": arm.name, "start_deg": np.degrees(start).tolist(),
           "goal_deg": np.degrees(goal).tolist(), "tf_s": move.t_f, "band": list(band),
           "designs": [d.to_dict() for d in designs]}
    _assumptions(args, out)
    out["wall_s"] = time.perf_counter() - t_start
    if args.json:
        from flexjoint.experiments.arm_compare import finite_or_none

        emit_json(finite_or_none(out))
        return EXIT_OK
    print(f"robot: {arm.name}, move ("
          + ", ".join(f"{v:g}" for v in out["start_deg"]) + ") -> ("
          + ", ".join(f"{v:g}" for v in out["goal_deg"]) + f") deg in {move.t_f:g} s, band "
          f"K x [{band[0]:g}, {band[1]:g}]")
    for d in designs:
        lo, hi = d.stable_interval
        s_lo, s_hi = d.search_range
        def end(v, lim, word):
            return f"{word} {v:.3g}" if abs(v - lim) < 1e-12 else f"{v:.3g}"

        print(f"{d.controller}: stable over K x [{end(lo, s_lo, '<=')}, {end(hi, s_hi, '>=')}] "
              f"({d.method}; resolution ~{100 * d.resolution:.2g} %)")
        print("  gains: " + ", ".join(
            f"{k} = " + (", ".join(f"{x:.4g}" for x in v) if isinstance(v, list) else f"{v}")
            for k, v in d.gains.items()))
        for side, c in d.confirmed.items():
            res = "diverged" if c["residual_rad"] is None else f"{c['residual_rad']:.3g} rad"
            print(f"  simulated at the band's {side} end K x {c['scale']:g}: "
                  + ("stable" if c["stable"] else "NOT stable") + f", residual {res}"
                  + (f" ({c['note']})" if c["note"] else ""))
        for c in d.candidates:
            iv = c["stable_interval"]
            print(f"  tried T_s = {c['T_s']:g} s: " + (
                "unstable at nominal" if iv is None else
                f"stable over K x [{end(iv[0], s_lo, '<=')}, {end(iv[1], s_hi, '>=')}]"))
        print("  verdict: " + ("band covered" if d.success else "band NOT covered"))
    _print_assumptions(out)
    print(f"wall time [s]: {out['wall_s']:.2f}")
    return EXIT_OK


def out_path_type():
    from flexjoint.cli._common import out_path

    return out_path


def _apply_compare_config(args) -> None:
    _apply_arm_config(args, _COMPARE_KEYS, ("start_deg", "goal_deg", "torque_limit", "plan"),
                      dest={"plan": "planners"})


def _compare_impl(args) -> int:
    import dataclasses
    import time

    from flexjoint.experiments.arm_compare import (
        case_label,
        compare_planners,
        comparison_rows,
        finite_or_none,
        result_cases,
    )
    from flexjoint.optimize.arm_planners import PLANNERS, minimum_duration
    from flexjoint.optimize.arm_problem import ArmMove

    t_start = time.perf_counter()
    _apply_compare_config(args)
    arm = _load_arm(args)
    arm, start, goal = _arm_and_move(args, arm)
    n = arm.n_joints
    limit = (None if args.torque_limit is None
             else _joint_values("--torque-limit", args.torque_limit, n, arm.name))
    planners = tuple(args.planners) if args.planners else None
    if planners:
        bad = [p for p in planners if p not in PLANNERS]
        if bad:
            raise InvalidParameterError(
                f"--plan: unknown planner {bad[0]!r}; use some of {', '.join(PLANNERS)}")
    seed = 0 if args.seed is None else int(args.seed)
    if seed < 0:
        raise InvalidParameterError(f"--seed must be >= 0, got {seed}")
    model = arm.replace(torque_limit=np.inf)   # limits are a planning constraint, not a clip
    try:
        move = ArmMove(model, start, goal, t_f=1.5 if args.tf is None else float(args.tf),
                       torque_limit=limit, controller=args.controller or DEFAULT_CONTROLLER,
                       settle=1.5 if args.settle is None else float(args.settle),
                       **({} if args.stiffness_band is None else
                          {"stiffness_band": tuple(args.stiffness_band)}),
                       **({} if args.payload_scale is None else
                          {"payload_scale": float(args.payload_scale)}))
    except InvalidParameterError as exc:
        raise InvalidParameterError(_cli_names(str(exc))) from None
    _check_feasible(move)
    dt = (1e-4 if move.controller == "finite-time" else 1e-3) if args.dt is None else args.dt
    if not dt <= min(move.t_f, move.settle) / 10:
        raise InvalidParameterError(
            f"--dt {dt:g} s is too coarse for a {move.t_f:g} s move and a {move.settle:g} s "
            f"settle window (>= 10 samples each); pass --dt <= "
            f"{min(move.t_f, move.settle) / 10:g} s")
    from flexjoint.experiments.arm_compare import CASES, DEFAULT_PLANNERS

    n_sims = len(planners or DEFAULT_PLANNERS) * (
        len(CASES) * (1 if args.no_open_loop else 2)
        + (13 if args.sensitivity is None else len(args.sensitivity))
        + (40 if args.min_duration else 0))
    _arm_budget(args, n, runs=n_sims, t_span=move.t_f + move.settle, dt=dt,
                fix="raise --dt, or pass fewer --sensitivity scales or --plan")
    claim = None
    if args.out is not None:
        from flexjoint._io import claim_folder

        desc = {k: ([None if isinstance(x, float) and not math.isfinite(x) else x for x in v]
                    if isinstance(v, list) else v) for k, v in arm.describe().items()}
        identity = {"robot": arm.name, "arm": desc,
                    "start_rad": start.tolist(), "goal_rad": goal.tolist(), "t_f": move.t_f,
                    "torque_limit": None if limit is None else limit.tolist(),
                    "controller": move.controller, "settle": move.settle,
                    "planners": list(planners or ()), "seed": seed,
                    "min_duration": bool(args.min_duration),
                    "open_loop": not args.no_open_loop, "mujoco": not args.no_mujoco,
                    "quick": bool(args.quick),
                    "dt": args.dt, "sensitivity": args.sensitivity}
        claim = claim_folder(args.out, command="arm compare", identity=identity, seed=seed,
                             allow_same=True)
    try:
        kw = {} if planners is None else {"planners": planners}
        so = {} if args.dt is None else {"dt": float(args.dt)}
        if args.sample_time is not None:
            so["sample_time"] = float(args.sample_time)
        if so:
            kw["sim_options"] = so
        if args.sensitivity is not None:
            kw["sensitivity_scales"] = sorted(args.sensitivity)
        if args.quick:
            from flexjoint.experiments.arm_compare import QUICK

            kw["planner_options"] = {k: dict(v) for k, v in QUICK["planner_options"].items()}
            kw["band_points"] = QUICK["band_points"]
            kw.setdefault("sensitivity_scales", list(QUICK["sensitivity_scales"]))
        bar = _compare_progress(len(planners or DEFAULT_PLANNERS))
        try:
            result = compare_planners(move, seed=seed, open_loop=not args.no_open_loop,
                                      mujoco=not args.no_mujoco, progress=bar, **kw)
        finally:
            if bar is not None:
                bar.close()
        if args.min_duration:
            mins = {}
            for row in result["planners"]:
                name = row["name"]
                opts = {"seed": seed} if name in ("hotp-pso", "robust-minmax") else {}
                mins[name] = minimum_duration(
                    name, dataclasses.replace(move), torque_limit=limit, planner_options=opts,
                    sim_options=so or None).to_dict()
            result["minimum_duration"] = mins
            if mins and not any(m["success"] for m in mins.values()):
                first = next(iter(mins.values()))
                raise InvalidParameterError(
                    "--min-duration is infeasible for every planner: " + first["message"])
        result["wall_s"] = time.perf_counter() - t_start
        if args.quick:
            from flexjoint.experiments.arm_compare import QUICK

            result["quick"] = QUICK
        _assumptions(args, result)
        result = finite_or_none(result)     # strict JSON: a diverged/infeasible value is null
        if claim is not None:
            from flexjoint._io import atomic_write_json
            from flexjoint.presentation.plotting.arm_plans import sensitivity_figure
            from flexjoint.presentation.plotting.beyond import save_figure

            atomic_write_json(args.out / "compare.json", result)
            save_figure(sensitivity_figure(result), args.out / "sensitivity.png")
            result["out"] = str(args.out)
    finally:
        if claim is not None:
            claim.release()
    if args.json:
        emit_json(result)
        return EXIT_OK
    mv = result["move"]
    def degs(v):
        return "(" + ", ".join(f"{float(x):g}" for x in v) + ")"

    print(f"robot: {arm.name}, {degs(mv['start_deg'])} -> {degs(mv['goal_deg'])} deg, "
          f"t_f = {move.t_f:g} s, controller {result['controller']}")
    head = ["planner", "duration [s]", *(case_label(c) for c in result_cases(result)),
            "peak |tau| [N m]"]
    rows = comparison_rows(result)
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    print("residual vibration [rad], closed loop:")
    print("  " + "  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True)))
    for r in rows:
        print("  " + "  ".join(v.ljust(w) for v, w in zip(r, widths, strict=True)))
    if not args.no_open_loop:
        print("open loop (feed-forward torque replayed):")
        for r in comparison_rows(result, open_loop=True):
            print("  " + "  ".join(v.ljust(w) for v, w in zip(r, widths, strict=True)))
    for row in result["planners"]:
        if not row["success"]:
            print(f"note: {row['name']}: {row['message']}")
    if any(r["name"] == "quintic" for r in result["planners"]):
        from flexjoint.experiments.arm_compare import BAND_GRID_POINTS, target_verdict

        v = target_verdict(result)
        lo, hi = result["move"]["stiffness_band"]
        print(f"target (>= {v['nominal']:g}x below the quintic at nominal, >= {v['band']:g}x at "
              f"both stiffness-band ends K x{lo:g}, x{hi:g}): "
              + (", ".join(v["met_by"]) if v["met_by"] else "met by no planner"))
        grid = v.get("band_grid")
        if grid:
            def worst(name):
                f, s = grid["min_factor"][name]
                return (f"diverged at K x{s:.4g}" if f is None
                        else f"min {f:.3g}x at K x{s:.4g}")

            coarse = grid["points"] < BAND_GRID_POINTS
            print(("on a coarse band grid (--quick: " if coarse else "across the band (")
                  + f"{grid['points']} stiffness points in [{lo:g}, {hi:g}], "
                  + (f"not the {BAND_GRID_POINTS} a band claim needs; " if coarse else "")
                  + f">= {v['band']:g}x at every point): "
                  + (", ".join(grid["met_by"]) if grid["met_by"] else "met by no planner")
                  + " (" + "; ".join(f"{n} {worst(n)}" for n in grid["min_factor"]) + ")")
    mj = result.get("mujoco")
    if mj:
        if "error" in mj:
            print(f"MuJoCo replay: {mj['error']}")
        else:
            print(f"MuJoCo replay of the best plan ({mj['plan']}): residual "
                  f"{mj['residual_rad']:.3g} rad (flexjoint open loop "
                  f"{mj['flexjoint_open_loop_residual_rad']:.3g} rad, max angle difference "
                  f"{mj['max_abs_diff_rad']:.3g} rad)")
    for name, m in (result.get("minimum_duration") or {}).items():
        shown = f"{m['duration_s']:.4g} s" if m["success"] else "infeasible"
        print(f"minimum duration {name}: {shown} ({m['message']})")
    _print_assumptions(result)
    if "out" in result:
        print(f"wrote {args.out / 'compare.json'} and sensitivity.png")
    return EXIT_OK


def _compare_progress(n_planners: int):
    """A tqdm bar on stderr (a terminal only, else ``None``) for ``compare_planners``'
    ``progress(text)``: one step per planner, the band check and the MuJoCo replay; the
    stage's text as its postfix (every call redraws it, so the elapsed time ticks)."""
    import sys

    if not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    bar = tqdm(total=n_planners + 2, desc="arm compare", unit="stage", file=sys.stderr,
               dynamic_ncols=True, leave=False)
    seen: list[str] = []

    def update(text: str) -> None:
        head = text.split(":")[0]
        if head not in seen:
            if seen and bar.n < bar.total:
                bar.update(1)
            seen.append(head)
        bar.set_postfix_str(text, refresh=True)

    update.close = bar.close
    return update


def _check_feasible(move) -> None:
    """Refuse (exit 2) a move no plan can satisfy: holding torque over the limit, a robustness
    case whose arm cannot hold the start or goal pose with the motors held."""
    from flexjoint.analysis.arm_vibration import perturbed_arm
    from flexjoint.analysis.modes import held_motor_modes

    arm = move.arm
    if move.torque_limit is not None:
        for name, q in (("start", move.start), ("goal", move.goal)):
            g = np.abs(arm.gravity(q))
            over = np.flatnonzero(g > move.torque_limit)
            if over.size:
                j = int(over[0])
                raise InvalidParameterError(
                    f"--torque-limit is infeasible: joint {j + 1} needs {g[j]:.4g} N m just to "
                    f"hold the {name} pose against gravity, above its limit "
                    f"{move.torque_limit[j]:.4g} N m; raise the limit")
    cases = {f"--stiffness-band low end {move.stiffness_band[0]:g}":
             perturbed_arm(arm, stiffness_scale=move.stiffness_band[0]),
             f"--payload-scale {move.payload_scale:g}":
             perturbed_arm(arm, payload_scale=move.payload_scale)}
    for what, a in cases.items():
        for name, q in (("start", move.start), ("goal", move.goal)):
            if not held_motor_modes(a, q).stable:
                raise InvalidParameterError(
                    f"{what} is infeasible: with it the {name} pose is not a stable "
                    "equilibrium with the motors held (K + dg/dq is not positive definite); "
                    "narrow the band")


def _cli_names(msg: str) -> str:
    """ArmMove's messages with the CLI's option names."""
    for key, opt in (("start[", "--start["), ("goal[", "--goal["), ("t_f ", "--tf "),
                     ("torque_limit", "--torque-limit"), ("settle", "--settle")):
        if msg.startswith(key):
            return opt + msg[len(key):]
    return msg
