"""``flexjoint vibration`` and ``flexjoint optimize``: residual vibration and its PSO optimum.

Thin layer over :mod:`flexjoint.analysis.vibration` and :mod:`flexjoint.optimize` (paper §3.1-3.2,
§4.1). Angles on the command line are in degrees; the library works in radians.
"""

from __future__ import annotations

from flexjoint.cli._common import (
    EXIT_OK,
    add_budget_options,
    add_config_option,
    add_options,
    apply_config,
    check_budget,
    deg,
    emit_json,
)
from flexjoint.errors import InvalidParameterError, check_bounds
from flexjoint.models.params import JointParams

__all__ = ["register"]

_PLANT = ("plant.K", "plant.J_m", "plant.J_l", "plant.Mgl")
VIBRATION_OPTIONS = (*_PLANT, "trajectory.plan", "trajectory.eps6", "trajectory.tf",
                     "trajectory.start_deg", "trajectory.goal_deg")
OPTIMIZE_OPTIONS = (*_PLANT, "pso.particles", "pso.iterations", "pso.seed",
                    "pso.eps6_bounds", "pso.tf_bounds", "pso.w_max", "pso.w_min", "pso.c1",
                    "pso.c2")
#: solve_ivp DOP853 steps per oscillation period at rtol 1e-12 (measured order of magnitude)
_STEPS_PER_PERIOD = 100
_IVP_RATE = 2e4           # solve_ivp steps per second
_PSO_RATE = 2e6           # compiled residual evaluations per second


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "vibration",
        help="residual vibration of a rest-to-rest motor plan (closed form, eq. 45 corrected)",
        description=(
            "Residual vibration amplitude of the link after a rest-to-rest motor plan "
            "(motor command of eq. 18, link eq. 17, paper parameters of section 4.1). "
            "Angles in degrees. Defaults: the HOTP of eq. 58, 5° -> 45°."),
    )
    add_options(p, "vibration", VIBRATION_OPTIONS)
    p.add_argument("--simulate", action="store_true",
                   help="also integrate eq. 17 numerically (scipy solve_ivp, DOP853)")
    p.add_argument("--json", action="store_true", help="print machine-readable JSON")
    add_budget_options(p, "solver steps (--simulate)")
    add_config_option(p)
    p.set_defaults(handler=_vibration)

    o = subparsers.add_parser(
        "optimize",
        help="PSO of the HOTP residual vibration over (eps6, t_f)",
        description=(
            "Global-best PSO (inertia 0.8 -> 0.4, c1 = c2 = 2) of the corrected eq. 45 over "
            "(ε6, t_f), paper parameters of section 4.1."),
    )
    add_options(o, "optimize", OPTIMIZE_OPTIONS)
    o.add_argument("--json", action="store_true", help="print machine-readable JSON")
    add_budget_options(o, "residual evaluations (particles x (iterations + 1))")
    add_config_option(o)
    o.set_defaults(handler=_optimize)


def _plant(args) -> JointParams:
    return JointParams(K=args.K, J_m=args.Jm, J_l=args.Jl, Mgl=args.Mgl)


def _build_trajectory(args):
    from flexjoint.trajectories import HOTP, Cubic, quintic

    tf = args.tf
    eta0, etaf = deg(args.start), deg(args.goal)
    if eta0 == etaf:
        raise InvalidParameterError(
            f"--start and --goal must differ (the residual per unit move is undefined), got "
            f"both {args.start!r} deg; choose a non-zero move"
        )
    if args.plan == "hotp":
        return HOTP(args.eps6, tf, eta0, etaf), args.eps6
    if args.plan == "quintic":
        return quintic(tf, eta0, etaf), 0.0
    return Cubic(tf, eta0, etaf), None


def _vibration(args) -> int:
    import math

    from flexjoint.analysis.vibration import residual_vibration, simulate_residual
    from flexjoint.errors import check_finite_result

    apply_config(args, "vibration")  # defaults < --config < explicit options, validated
    params = _plant(args)
    traj, eps6 = _build_trajectory(args)
    if args.simulate:
        periods = params.omega * traj.t_f / (2 * math.pi)
        steps = _STEPS_PER_PERIOD * (periods + 2)
        check_budget(args, steps=steps, memory_bytes=steps * 200 + 50e6,
                     seconds=steps / _IVP_RATE, unit="solver steps",
                     fix=f"the plan spans {periods:.3g} oscillation periods: shorten --tf or "
                         "drop --simulate (the closed form is exact)")
    res = residual_vibration(traj, params)
    out = {
        "plan": args.plan,
        "eps6": eps6,
        "tf_s": traj.t_f,
        "start_deg": args.start,
        "goal_deg": args.goal,
        "omega_rad_s": params.omega,
        "residual_amplitude_normalized": res.normalized,
        "residual_amplitude_rad": res.rad,
        "residual_amplitude_deg": res.deg,
    }
    if args.simulate:
        sim = simulate_residual(traj, params)
        out["simulated_residual_amplitude_normalized"] = sim.normalized
        out["simulated_residual_amplitude_rad"] = sim.rad
    for k, v in out.items():
        if isinstance(v, float):
            check_finite_result(k, v, hint="use a smaller --eps6, --tf or move")
    if args.json:
        emit_json(out)
    else:
        label = args.plan + (f" (eps6 = {eps6:g})" if args.plan == "hotp" else "")
        print(f"plan            : {label}, t_f = {traj.t_f:g} s, "
              f"{args.start:g} deg -> {args.goal:g} deg")
        print(f"residual (norm.): {res.normalized:.6e} per unit move")
        print(f"residual        : {res.rad:.6e} rad = {res.deg:.6e} deg")
        if args.simulate:
            print(f"simulated       : {out['simulated_residual_amplitude_normalized']:.6e} "
                  "per unit move (solve_ivp DOP853, rtol 1e-12)")
    return EXIT_OK


def _optimize(args) -> int:
    from flexjoint.optimize import TF_MIN_S, optimize_hotp

    cfg = apply_config(args, "optimize")
    kind = cfg.get("trajectory", {}).get("plan", "hotp")
    if kind != "hotp":
        raise InvalidParameterError(
            f"optimize works on the HOTP only, got [trajectory] plan = {kind!r}; set "
            "plan = \"hotp\" (the quintic is eps6 = 0, inside the default bounds)"
        )
    eps6_bounds = check_bounds("--eps6-bounds", args.eps6_bounds)
    tf_bounds = check_bounds("--tf-bounds", args.tf_bounds, unit="s")
    if tf_bounds[0] <= 0.0:
        raise InvalidParameterError(
            f"--tf-bounds LO must be > 0 s, got {tf_bounds[0]!r} s; e.g. --tf-bounds "
            f"{TF_MIN_S} 5"
        )
    evals = args.particles * (args.iterations + 1)
    check_budget(args, steps=evals, memory_bytes=args.particles * 400 + 50e6,
                 seconds=evals / _PSO_RATE, unit="residual evaluations",
                 fix="use fewer --particles or --iterations")
    opt = optimize_hotp(_plant(args), eps6_bounds=eps6_bounds, tf_bounds=tf_bounds,
                        n_particles=args.particles, iterations=args.iterations, rng=args.seed,
                        w_start=args.w_max, w_end=args.w_min, c1=args.c1, c2=args.c2)
    out = opt.to_dict()
    if args.json:
        emit_json(out)
    else:
        print(f"optimum   : eps6 = {opt.eps6:.10g}, t_f = {opt.t_f:.10g} s")
        print(f"residual  : {opt.residual_normalized:.3e} per unit move")
        print(f"PSO       : {opt.pso.n_particles} particles, {opt.pso.iterations} iterations, "
              f"{opt.pso.n_evaluations} evaluations, seed {opt.pso.seed}")
        print("paper     : eps6 = 0.0039761, t_f = 2.928 s (PSO, section 4.1; eq. 58 tracks "
              "eps6 = 4.2146e-3; see docs/paper-errata.md)")
    return EXIT_OK

