"""``flexjoint compare``: the planner comparison beyond the paper.

``compare``: every planner (HOTP, quintic, cubic, flatness, ZV/ZVD/EI shaping, zero-residual
and robust polynomial families, PSO min-max) on the same move: residual at the nominal
frequency and at ±10 %, peak ideal torque, duration; sensitivity curves (±30 %), peak
torque vs duration and the shortest duration under a common torque budget.

``flexjoint montecarlo`` lives in :mod:`flexjoint.cli.montecarlo`.

Angles on the command line are in degrees.
"""

from __future__ import annotations

from pathlib import Path

from flexjoint.cli._common import (
    EXIT_OK,
    add_config_option,
    add_options,
    apply_config,
    deg,
    emit_json,
    out_path,
)
from flexjoint.errors import InvalidParameterError

__all__ = ["register"]

_PLANT = ("plant.K", "plant.J_m", "plant.J_l", "plant.Mgl")
COMPARE_OPTIONS = (*_PLANT, "trajectory.tf", "trajectory.start_deg", "trajectory.goal_deg",
                   "pso.seed", "output.format")


def register(subparsers) -> None:
    c = subparsers.add_parser(
        "compare",
        help="compare all motor planners: residual, ±10 %% sensitivity, peak torque",
        description=(
            "Compare every planner (paper's HOTP, quintic, cubic, flatness-based, ZV/ZVD/EI "
            "input shaping, zero-residual and robust polynomial families, PSO min-max) on "
            "the same move of the paper's plant. Angles in degrees."),
    )
    add_options(c, "compare", COMPARE_OPTIONS,
                helps={"pso.seed": "seed of the PSO-based planners"})
    c.add_argument("--out", type=out_path, default=None, metavar="DIR",
                   help="write comparison.json, table.csv and figures (PNG) to DIR")
    c.add_argument("--json", action="store_true", help="print machine-readable JSON")
    add_config_option(c)
    c.set_defaults(handler=_compare)


# ------------------------------------------------------------------------------ compare
def _prepare_out(out: Path | None) -> None:
    """Create the output folder or raise a one-line usage error."""
    if out is None:
        return
    from flexjoint._io import refuse_foreign_folder

    if out.is_dir():
        refuse_foreign_folder(out, "compare")    # never into another command's owned folder
    if out.exists() and not out.is_dir():
        raise InvalidParameterError(f"--out {str(out)!r} is not a directory; pass a folder path")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InvalidParameterError(
            f"--out {str(out)!r} cannot be created ({exc.strerror}); pass a writable folder"
        ) from None


def _fmt(v, spec=".3e"):
    return format("-", ">" + spec.split(".")[0]) if v is None else format(v, spec)




def _compare(args) -> int:
    from flexjoint._io import atomic_write_json, atomic_write_text
    from flexjoint.experiments.beyond import (
        comparison_table,
        equal_torque_durations,
        hotp_limits,
        sensitivity_data,
        torque_vs_duration,
    )
    from flexjoint.models.params import JointParams

    def check():
        if not args.tf > 0:
            raise InvalidParameterError(f"--tf must be > 0 s, got {args.tf!r} s")
        if args.start == args.goal:
            raise InvalidParameterError(
                f"--start and --goal must differ (got {args.start!r} deg for both); residuals "
                "are per unit move"
            )
        if args.seed < 0:
            raise InvalidParameterError(f"--seed must be >= 0, got {args.seed}")

    resolved = apply_config(args, "compare")  # defaults < --config < options, validated
    check()
    _prepare_out(args.out)
    p = JointParams(**resolved["plant"])
    eta0, etaf = deg(args.start), deg(args.goal)
    table = comparison_table(args.tf, p, eta0=eta0, etaf=etaf, rng=args.seed)
    sens = sensitivity_data(args.tf, p, eta0=eta0, etaf=etaf, rng=args.seed)
    torque = torque_vs_duration(p, eta0=eta0, etaf=etaf)
    equal = equal_torque_durations(p, eta0=eta0, etaf=etaf, rng=args.seed)
    out = {"t_f_s": args.tf, "start_deg": args.start, "goal_deg": args.goal, "seed": args.seed,
           "params": p.to_dict(), "table": table, "sensitivity": sens,
           "torque_vs_duration": torque, "equal_torque": equal,
           "hotp_limits": hotp_limits(p, t_f=args.tf)}
    if args.out is not None:
        from flexjoint.config import save_resolved
        from flexjoint.presentation.plotting.beyond import (
            save_figure,
            sensitivity_figure,
            torque_figure,
        )

        atomic_write_json(args.out / "comparison.json", out)
        save_resolved(args.out, resolved)
        cols = ["planner", "duration_s", "residual_nominal_rad", "residual_minus10_rad",
                "residual_plus10_rad", "residual_band10_max_normalised", "peak_torque_Nm"]
        lines = [",".join(cols)] + [",".join("" if r[k] is None else str(r[k]) for k in cols)
                                    for r in table]
        atomic_write_text(args.out / "table.csv", "\n".join(lines) + "\n")
        save_figure(sensitivity_figure(sens), args.out / f"sensitivity.{args.format}")
        save_figure(torque_figure(torque), args.out / f"torque.{args.format}")
        out["files"] = sorted(str(f) for f in args.out.iterdir())
    if args.json:
        emit_json(out)
        return EXIT_OK
    delta = abs(etaf - eta0)
    print(f"Planner comparison: move {args.start:g}° -> {args.goal:g}°, t_f = {args.tf:g} s, "
          f"ω = {p.omega:.4f} rad/s (residual amplitudes in mrad; move {1e3 * delta:.1f} mrad)")
    hdr = (f"{'planner':16s} {'T [s]':>7s} {'A(ω)':>10s} {'A(0.9ω)':>10s} {'A(1.1ω)':>10s} "
           f"{'max ±10%':>10s} {'peak τ [N·m]':>12s}")
    print(hdr)
    print("-" * len(hdr))
    for r in table:
        print(f"{r['planner']:16s} {r['duration_s']:7.3f} "
              f"{1e3 * r['residual_nominal_rad']:10.3e} {1e3 * r['residual_minus10_rad']:10.3e} "
              f"{1e3 * r['residual_plus10_rad']:10.3e} "
              f"{1e3 * delta * r['residual_band10_max_normalised']:10.3e} "
              f"{_fmt(r['peak_torque_Nm'], '12.3f')}")
    print(f"\nShortest duration with residual <= {equal['tol_normalised']:g} per unit move and "
          f"peak torque <= {equal['torque_limit_Nm']:.3f} N·m (quintic's at 3 s):")
    for r in equal["rows"]:
        print(f"  {r['planner']:16s} t_f = {_fmt(r['t_f_s'], '.4f')} s, "
              f"peak τ = {_fmt(r['peak_torque_Nm'], '.3f')} N·m")
    lim = out["hotp_limits"]
    print(f"\nHOTP ε6 is perpendicular to the quintic in the complex plane (max |Im| "
          f"{lim['max_abs_imag_quintic_rotated']:.1e}): best ε6 at any fixed t_f is 0; zero "
          f"residual only at t_f = {', '.join(f'{z:.4f}' for z in lim['quintic_zero_durations_s'])}"
          " s.")
    if args.out is not None:
        print(f"wrote {len(out['files'])} files to {args.out}")
    return EXIT_OK
