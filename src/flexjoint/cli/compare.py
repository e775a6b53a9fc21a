"""``flexjoint compare`` and ``flexjoint montecarlo``: the studies beyond the paper.

``compare``: every planner (HOTP, quintic, cubic, flatness, ZV/ZVD/EI shaping, zero-residual
and robust polynomial families, PSO min-max) on the same move: residual at the nominal
frequency and at ±10 %, peak ideal torque, duration; sensitivity curves (±30 %), peak
torque vs duration and the shortest duration under a common torque budget.

``montecarlo``: closed loop with both controllers under parameter spread and disturbances,
seeded, resumable (``--out DIR --resume``); percentiles and histograms.

Angles on the command line are in degrees.
"""

from __future__ import annotations

import math
import sys
import time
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
COMPARE_OPTIONS = (*_PLANT, "trajectory.tf", "trajectory.eta0_deg", "trajectory.etaf_deg",
                   "pso.seed", "output.format")
MONTECARLO_OPTIONS = (
    *_PLANT, "montecarlo.samples", "montecarlo.seed", "montecarlo.controller",
    "montecarlo.spread", "montecarlo.distribution", "montecarlo.step_amplitude",
    "montecarlo.sin_amplitude", "montecarlo.noise_rms", "simulation.dt", "simulation.x0",
    "simulation.tol", "montecarlo.planner", "montecarlo.plan_tf", "trajectory.eta0_deg",
    "trajectory.etaf_deg", ("montecarlo.command", "motor_command"), "montecarlo.chunk_size",
)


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

    m = subparsers.add_parser(
        "montecarlo",
        help="Monte Carlo of the closed loop under parameter spread and disturbances",
        description=(
            "Closed loop (fixed-time and/or finite-time NTSMC, nominal model in the "
            "controller) tracking the paper's plan (eq. 58) on plants with K, J_m, J_l, Mgl "
            "perturbed and random step/sinusoid/band-limited disturbances. Seeded; with "
            "--out DIR the finished chunks are kept and --resume continues a run."),
    )
    add_options(m, "montecarlo", MONTECARLO_OPTIONS, helps={
        "montecarlo.planner": "motor plan tracked: 'paper' (eq. 58: HOTP ε6 = 4.2146e-3, "
                              "t_f = 2.928 s) or a planner of 'flexjoint compare' (e.g. "
                              "flatness, robust-9)",
        "montecarlo.plan_tf": "plan duration for --planner other than 'paper' (absent: 3 s)"})
    m.add_argument("--out", type=out_path, default=None, metavar="DIR",
                   help="keep chunks, summary.json and histograms in DIR")
    m.add_argument("--resume", action="store_true",
                   help="continue an interrupted run in --out DIR (same result)")
    m.add_argument("--quiet", action="store_true", help="no progress bar")
    m.add_argument("--json", action="store_true", help="print machine-readable JSON")
    add_config_option(m)
    m.set_defaults(handler=_montecarlo)


# ------------------------------------------------------------------------------ compare
def _prepare_out(out: Path | None) -> None:
    """Create the output folder or raise a one-line usage error."""
    if out is None:
        return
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
        if args.eta0 == args.etaf:
            raise InvalidParameterError(
                f"--eta0 and --etaf must differ (got {args.eta0!r} deg for both); residuals "
                "are per unit move"
            )
        if args.seed < 0:
            raise InvalidParameterError(f"--seed must be >= 0, got {args.seed}")

    resolved = apply_config(args, "compare")  # defaults < --config < options, validated
    check()
    _prepare_out(args.out)
    p = JointParams(**resolved["plant"])
    eta0, etaf = deg(args.eta0), deg(args.etaf)
    table = comparison_table(args.tf, p, eta0=eta0, etaf=etaf, rng=args.seed)
    sens = sensitivity_data(args.tf, p, eta0=eta0, etaf=etaf, rng=args.seed)
    torque = torque_vs_duration(p, eta0=eta0, etaf=etaf)
    equal = equal_torque_durations(p, eta0=eta0, etaf=etaf, rng=args.seed)
    out = {"t_f_s": args.tf, "eta0_deg": args.eta0, "etaf_deg": args.etaf, "seed": args.seed,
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
    print(f"Planner comparison: move {args.eta0:g}° -> {args.etaf:g}°, t_f = {args.tf:g} s, "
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


# --------------------------------------------------------------------------- montecarlo
class _Progress:
    """A one-line progress bar on stderr (only on a terminal)."""

    def __init__(self, enabled: bool):
        self.enabled = enabled and sys.stderr.isatty()
        self.t0 = time.monotonic()

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled:
            return
        frac = done / total if total else 1.0
        n = int(30 * frac)
        el = time.monotonic() - self.t0
        left = f"~{el / frac - el:5.1f} s left" if frac > 0 else "starting"
        sys.stderr.write(f"\r  [{'#' * n}{'.' * (30 - n)}] {done}/{total} samples "
                         f"{el:5.1f} s elapsed, {left} ")
        if done >= total:
            sys.stderr.write("\n")
        sys.stderr.flush()


def _mc_reference(args, params):
    from flexjoint.experiments.beyond import PLANNER_NAMES, make_planner
    from flexjoint.trajectories.polynomial import HOTP

    if args.eta0 == args.etaf:
        raise InvalidParameterError(
            f"--eta0 and --etaf must differ (got {args.eta0!r} deg for both)")
    eta0, etaf = deg(args.eta0), deg(args.etaf)
    if args.planner == "paper":
        if args.tf is not None:
            raise InvalidParameterError(
                "--tf applies to --planner other than 'paper' (eq. 58 fixes t_f = 2.928 s)")
        return HOTP(4.2146e-3, 2.928, eta0, etaf)
    if args.planner not in PLANNER_NAMES:
        raise InvalidParameterError(
            f"--planner must be 'paper' or one of {', '.join(PLANNER_NAMES)}, "
            f"got {args.planner!r}")
    tf = 3.0 if args.tf is None else args.tf
    if not tf > 0:
        raise InvalidParameterError(f"--tf must be > 0 s, got {tf!r} s")
    return make_planner(args.planner, tf, params, eta0, etaf, rng=args.seed)


def _montecarlo(args) -> int:
    from flexjoint._io import atomic_write_json
    from flexjoint.studies.montecarlo import MonteCarloConfig, default_controllers, run_montecarlo

    def check():
        if args.samples < 1:
            raise InvalidParameterError(f"--samples must be >= 1, got {args.samples}")
        if args.seed < 0:
            raise InvalidParameterError(f"--seed must be >= 0, got {args.seed}")

    resolved = apply_config(args, "montecarlo")  # defaults < --config < options, validated
    mc = resolved.get("montecarlo", {})
    check()
    if args.resume and args.out is None:
        raise InvalidParameterError("--resume needs --out DIR (the directory of the run)")
    _prepare_out(args.out)
    from flexjoint.models.params import JointParams

    params = JointParams(**resolved["plant"])
    cfg = MonteCarloConfig(
        n_samples=args.samples, spread=args.spread, distribution=args.distribution,
        perturb=tuple(mc.get("perturb", ("K", "J_m", "J_l", "Mgl"))),
        step_amplitude=args.step, sin_amplitude=args.sin,
        sin_band=tuple(mc.get("sin_band", (0.2, 2.0))), noise_rms=args.noise,
        noise_band=tuple(mc.get("noise_band", (1.0, 20.0))),
        noise_components=int(mc.get("noise_components", 16)), dt=args.dt,
        tol=args.tol, chunk_size=args.chunk_size, x0=args.x0,
        command=args.motor_command,
    )
    reference = _mc_reference(args, params)
    ctrls = default_controllers()
    if args.controller != "both":
        ctrls = {args.controller: ctrls[args.controller]}
    prog = _Progress(not (args.quiet or args.json))
    res = run_montecarlo(cfg, params=params, reference=reference, controllers=ctrls,
                         seed=args.seed,
                         out_dir=None if args.out is None else args.out / "chunks",
                         resume=args.resume, progress=prog)
    out = res.to_dict()
    if args.out is not None:
        from flexjoint.config import save_resolved
        from flexjoint.presentation.plotting.beyond import montecarlo_figure, save_figure

        atomic_write_json(args.out / "summary.json", out)
        save_resolved(args.out, resolved)
        save_figure(montecarlo_figure(out["histograms"],
                                      title=f"Monte Carlo, {cfg.n_samples} samples, seed "
                                            f"{res.seed}, ±{100 * cfg.spread:g} % "
                                            f"{cfg.distribution}"),
                    args.out / "histograms.png")
    if args.json:
        emit_json(out)
        return EXIT_OK
    print(f"Monte Carlo: {cfg.n_samples} samples, seed {res.seed}, "
          f"{', '.join(cfg.perturb)} ±{100 * cfg.spread:g} % ({cfg.distribution}), "
          f"disturbance step ≤ {cfg.step_amplitude:g} N·m, sine {cfg.sin_amplitude:g} N·m, "
          f"noise {cfg.noise_rms:g} N·m rms; dt {cfg.dt:g} s, x0 {cfg.x0}, "
          f"command {cfg.command}; reference {res.reference['repr']}")
    units = {"residual_rad": ("residual [mrad]", 1e3), "convergence_time_s":
             ("conv. time [s]", 1.0), "peak_torque_Nm": ("peak τ [N·m]", 1.0),
             "max_error_rad": ("max |e1| [mrad]", 1e3)}
    for ctrl, metrics in res.summary().items():
        print(f"\n{ctrl} (diverged: {metrics['diverged']['count']})")
        print(f"  {'metric':18s} {'p5':>9s} {'p50':>9s} {'p95':>9s} {'max':>9s} {'valid':>6s}")
        for key, (label, scale) in units.items():
            row = metrics[key]
            vals = [row.get(k) for k in ("p5", "p50", "p95", "max")]
            txt = " ".join("        -" if v is None or not math.isfinite(v)
                           else f"{scale * v:9.4g}" for v in vals)
            print(f"  {label:18s} {txt} {row['n_valid']:6d}")
    if args.out is not None:
        print(f"\nwrote {args.out / 'summary.json'} and {args.out / 'histograms.png'}")
    return EXIT_OK
