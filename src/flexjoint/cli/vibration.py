"""``flexjoint vibration`` and ``flexjoint optimize``: residual vibration and its PSO optimum.

Thin layer over :mod:`flexjoint.analysis.vibration` and :mod:`flexjoint.optimize` (paper §3.1-3.2,
§4.1). Angles on the command line are in degrees; the library works in radians.
"""

from __future__ import annotations

from flexjoint.cli._common import (
    EXIT_OK,
    add_config_option,
    apply_config,
    deg,
    emit_json,
    explicit_options,
    finite_float,
)
from flexjoint.errors import InvalidParameterError, check_bounds, check_positive
from flexjoint.models.params import JointParams

__all__ = ["register"]

_TRAJECTORIES = ("hotp", "quintic", "cubic")


def _trajectory_name(text: str) -> str:
    # validated in the handler (not via argparse choices) so that the message names the
    # value and the admissible set in the library's style
    return text.strip().lower()


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "vibration",
        help="residual vibration of a rest-to-rest motor plan (closed form, eq. 45 corrected)",
        description=(
            "Residual vibration amplitude of the link after a rest-to-rest motor plan "
            "(motor command of eq. 18, link eq. 17, paper parameters of section 4.1). "
            "Angles in degrees."),
    )
    p.add_argument("--trajectory", type=_trajectory_name, default="hotp",
                   metavar="{hotp,quintic,cubic}", help="motor plan (default: hotp)")
    p.add_argument("--tf", type=finite_float, default=None, metavar="S",
                   help="plan duration t_f in s (> 0); required unless the --config file "
                        "sets [trajectory] tf")
    p.add_argument("--eps6", type=finite_float, default=None, metavar="X",
                   help="HOTP coefficient ε6 (hotp only; default 0.0039761, the paper's value)")
    p.add_argument("--eta0", type=finite_float, default=0.0, metavar="DEG",
                   help="initial link angle in degrees (default 0)")
    p.add_argument("--etaf", type=finite_float, default=10.0, metavar="DEG",
                   help="final link angle in degrees (default 10)")
    p.add_argument("--simulate", action="store_true",
                   help="also integrate eq. 17 numerically (scipy solve_ivp, DOP853)")
    p.add_argument("--json", action="store_true", help="print machine-readable JSON")
    add_config_option(p)
    p.set_defaults(handler=_vibration)

    o = subparsers.add_parser(
        "optimize",
        help="PSO of the HOTP residual vibration over (eps6, t_f)",
        description=(
            "Global-best PSO (inertia 0.8 -> 0.4, c1 = c2 = 2) of the corrected eq. 45 over "
            "(ε6, t_f), paper parameters of section 4.1."),
    )
    o.add_argument("--seed", type=int, default=0, metavar="N",
                   help="random seed (default 0; recorded in the output)")
    o.add_argument("--particles", type=int, default=50, metavar="N",
                   help="swarm size (default 50)")
    o.add_argument("--iterations", type=int, default=100, metavar="K",
                   help="PSO iterations (default 100)")
    o.add_argument("--eps6-bounds", type=finite_float, nargs=2, default=(0.0, 1.0),
                   metavar=("LO", "HI"), help="search interval of ε6 (default 0 1)")
    o.add_argument("--tf-bounds", type=finite_float, nargs=2, default=None,
                   metavar=("LO", "HI"), help="search interval of t_f in s (default 0.01 5)")
    o.add_argument("--json", action="store_true", help="print machine-readable JSON")
    add_config_option(o)
    o.set_defaults(handler=_optimize)


#: config key -> CLI dest (docs/config.md); explicit options win over the file
_VIBRATION_CONFIG = {
    "trajectory.kind": "trajectory",
    "trajectory.eps6": "eps6",
    "trajectory.tf": "tf",
    "trajectory.eta0_deg": "eta0",
    "trajectory.etaf_deg": "etaf",
}
_OPTIMIZE_CONFIG = {
    "pso.particles": "particles",
    "pso.iterations": "iterations",
    "pso.seed": "seed",
    "pso.eps6_bounds": ("eps6_bounds", tuple, list),
    "pso.tf_bounds": ("tf_bounds", tuple, list),
}


def _plant(cfg: dict) -> JointParams:
    plant = cfg.get("plant", {})
    return JointParams(**plant) if plant else JointParams.paper()


def _build_trajectory(args):
    from flexjoint.trajectories import HOTP, Cubic, quintic

    name = args.trajectory
    if args.tf is None:
        raise InvalidParameterError(
            "--tf is required (plan duration in s, > 0), e.g. --tf 2.928; or set [trajectory] "
            "tf in the --config file"
        )
    if name not in _TRAJECTORIES:
        raise InvalidParameterError(
            f"--trajectory must be one of {', '.join(_TRAJECTORIES)}, got {name!r}"
        )
    tf = check_positive("--tf", args.tf, unit="s")
    eta0, etaf = deg(args.eta0), deg(args.etaf)
    if eta0 == etaf:
        raise InvalidParameterError(
            f"--eta0 and --etaf must differ (the residual per unit move is undefined), got "
            f"both {args.eta0!r} deg; choose a non-zero move"
        )
    if name == "hotp":
        eps6 = 0.0039761 if args.eps6 is None else args.eps6
        return HOTP(eps6, tf, eta0, etaf), eps6
    if args.eps6 is not None and "eps6" in explicit_options(args):
        raise InvalidParameterError(
            f"--eps6 applies only to --trajectory hotp, got --trajectory {name} --eps6 "
            f"{args.eps6!r}; drop --eps6 (quintic means eps6 = 0)"
        )
    if name == "quintic":
        return quintic(tf, eta0, etaf), 0.0
    return Cubic(tf, eta0, etaf), None


def _check_vibration_options(args) -> None:
    if args.trajectory not in _TRAJECTORIES:
        raise InvalidParameterError(
            f"--trajectory must be one of {', '.join(_TRAJECTORIES)}, got {args.trajectory!r}"
        )
    if args.tf is not None:
        check_positive("--tf", args.tf, unit="s")


def _vibration(args) -> int:
    from flexjoint.analysis.vibration import residual_vibration, simulate_residual

    _check_vibration_options(args)  # command-line values first: messages name the option
    cfg = apply_config(args, "vibration", _VIBRATION_CONFIG)
    params = _plant(cfg)
    traj, eps6 = _build_trajectory(args)
    res = residual_vibration(traj, params)
    out = {
        "trajectory": args.trajectory,
        "eps6": eps6,
        "tf_s": traj.t_f,
        "eta0_deg": args.eta0,
        "etaf_deg": args.etaf,
        "omega_rad_s": params.omega,
        "residual_amplitude_normalized": res.normalized,
        "residual_amplitude_rad": res.rad,
        "residual_amplitude_deg": res.deg,
    }
    if args.simulate:
        sim = simulate_residual(traj, params)
        out["simulated_residual_amplitude_normalized"] = sim.normalized
        out["simulated_residual_amplitude_rad"] = sim.rad
    if args.json:
        emit_json(out)
    else:
        label = args.trajectory + (f" (eps6 = {eps6:g})" if args.trajectory == "hotp" else "")
        print(f"trajectory      : {label}, t_f = {traj.t_f:g} s, "
              f"{args.eta0:g} deg -> {args.etaf:g} deg")
        print(f"residual (norm.): {res.normalized:.6e} per unit move")
        print(f"residual        : {res.rad:.6e} rad = {res.deg:.6e} deg")
        if args.simulate:
            print(f"simulated       : {out['simulated_residual_amplitude_normalized']:.6e} "
                  "per unit move (solve_ivp DOP853, rtol 1e-12)")
    return EXIT_OK


def _check_optimize_options(args):
    from flexjoint.errors import check_int
    from flexjoint.optimize import TF_MIN_S

    eps6_bounds = check_bounds("--eps6-bounds", args.eps6_bounds)
    tf_bounds = (TF_MIN_S, 5.0) if args.tf_bounds is None else check_bounds(
        "--tf-bounds", args.tf_bounds, unit="s")
    if tf_bounds[0] <= 0.0:
        raise InvalidParameterError(
            f"--tf-bounds LO must be > 0 s, got {tf_bounds[0]!r} s; e.g. --tf-bounds "
            f"{TF_MIN_S} 5"
        )
    if args.seed < 0:
        raise InvalidParameterError(f"--seed must be >= 0, got {args.seed}; pass e.g. 0")
    check_int("--particles", args.particles, minimum=1)
    check_int("--iterations", args.iterations, minimum=1)
    return eps6_bounds, tf_bounds


def _optimize(args) -> int:
    from flexjoint.optimize import optimize_hotp

    _check_optimize_options(args)  # command-line values first: messages name the option
    cfg = apply_config(args, "optimize", _OPTIMIZE_CONFIG)
    kind = cfg.get("trajectory", {}).get("kind", "hotp")
    if kind != "hotp":
        raise InvalidParameterError(
            f"optimize works on the HOTP only, got [trajectory] kind = {kind!r}; set "
            "kind = \"hotp\" (the quintic is eps6 = 0, inside the default bounds)"
        )
    pso_cfg = cfg.get("pso", {})
    eps6_bounds, tf_bounds = _check_optimize_options(args)
    opt = optimize_hotp(_plant(cfg), eps6_bounds=eps6_bounds, tf_bounds=tf_bounds,
                        n_particles=args.particles, iterations=args.iterations, rng=args.seed,
                        w_start=pso_cfg.get("w_max", 0.8), w_end=pso_cfg.get("w_min", 0.4),
                        c1=pso_cfg.get("c1", 2.0), c2=pso_cfg.get("c2", 2.0))
    out = opt.to_dict()
    if args.json:
        emit_json(out)
    else:
        print(f"optimum   : eps6 = {opt.eps6:.10g}, t_f = {opt.t_f:.10g} s")
        print(f"residual  : {opt.residual_normalized:.3e} per unit move")
        print(f"PSO       : {opt.pso.n_particles} particles, {opt.pso.iterations} iterations, "
              f"{opt.pso.n_evaluations} evaluations, seed {opt.pso.seed}")
        print("paper     : eps6 = 0.0039761, t_f = 2.928 s (see docs/paper-errata.md)")
    return EXIT_OK

