"""``flexjoint track``: the closed-loop tracking simulation of section 4.2.

Thin layer over :func:`flexjoint.simulate` and :mod:`flexjoint.analysis.metrics`. Angles on the
command line in degrees; results in SI units with the unit in every JSON key.
"""

from __future__ import annotations

import math
import sys
import warnings
from pathlib import Path

from flexjoint.cli._common import (
    EXIT_OK,
    add_budget_options,
    add_config_option,
    add_options,
    apply_config,
    check_budget,
    deg,
    emit_json,
    library_solver,
    output_file,
)
from flexjoint.errors import DoubtfulSettingWarning, InvalidParameterError
from flexjoint.vocabulary import library_value

__all__ = ["register", "TRACK_OPTIONS", "estimate_track"]

#: the config keys ``track`` exposes as options (flags from flexjoint.config.SCHEMA)
TRACK_OPTIONS = (
    "plant.K", "plant.J_m", "plant.J_l", "plant.Mgl",
    "trajectory.eps6", "trajectory.tf", "trajectory.start_deg", "trajectory.goal_deg",
    "controller.kind", "controller.alpha", "controller.xi", "controller.Te", "controller.Ts",
    "controller.alpha_s", "controller.fe1", "controller.q1", "controller.q2",
    "controller.alpha1", "controller.alpha2", "controller.kappa1", "controller.kappa2",
    "controller.omega_sgn", "controller.sample_time",
    "simulation.dt", "simulation.duration", "simulation.method", "simulation.x0",
    "simulation.tol", "simulation.gravity_compensation",
)
#: measured throughput used by the up-front estimate (steps per second, one run, this
#: project's 2-core CI machine; only the order of magnitude matters)
_STEP_RATE = {"compiled": 2e6, "numpy": 3e4, "adaptive": 1e4}
#: bytes kept per saved output sample (time, state, reference, u, s, e1, e2, E and copies)
_BYTES_PER_SAMPLE = 800
#: RK4's stability limit on the imaginary axis, |λ dt| <= 2√2
_RK4_LIMIT = 2.0 * math.sqrt(2.0)


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "track",
        help="track the optimal HOTP with the fixed-time or finite-time NTSMC (section 4.2)",
        description=(
            "Simulate the flexible joint (eq. 2) with the fixed-time NTSMC (eqs. 49-54) or the "
            "finite-time NTSMC (eqs. 59-60) tracking the HOTP motor plan (eq. 58) and report "
            "convergence, reaching time, peak control, residual vibration, chattering and IAE. "
            "Defaults are the report's: plant at rest at 0 rad (e1(0) = --start), a 2 kHz digital "
            "controller (--sample-time 5e-4 s, zero-order hold) on the compiled RK4 at dt = "
            "5e-4 s over 6 s. Angles in degrees. Options of "
            "the other controller (--Ts with finite-time, --q1 with fixed-time) are errors."),
    )
    add_options(p, "track", TRACK_OPTIONS)
    p.add_argument("--plot", metavar="FILE", default=None, type=output_file(".png", ".svg", ".pdf"),
                   help="write the six panels of Figs. 9-12 (motor angle with reference, E, e1, "
                        "e2, u, s) to FILE (.png, .svg or .pdf)")
    p.add_argument("--animate", metavar="FILE.gif|FILE.mp4", default=None,
                   type=output_file(".gif", ".mp4"),
                   help="write an animation of the joint (stick figure, deflection E "
                        "exaggerated x5, trace of E) to FILE: .gif (Pillow) or .mp4 (needs "
                        "'pip install imageio-ffmpeg')")
    p.add_argument("--save", metavar="FILE", default=None, type=output_file(".npz", ".json"),
                   help="write the full time histories to FILE (.npz or .json); "
                        "resolved_config.toml is written beside --save/--plot files")
    p.add_argument("--json", action="store_true", help="print machine-readable JSON")
    add_budget_options(p)
    add_config_option(p)
    p.set_defaults(handler=_track)


def estimate_track(method: str, dt: float, duration: float) -> tuple[float, float, float]:
    """``(steps, bytes, seconds)`` of one ``track`` run, before it starts."""
    steps = duration / dt if dt > 0 else math.inf
    samples = steps + 1  # every step is kept (the report's resolution)
    kind = ("adaptive" if method in ("scipy", "dopri-compiled", "dop853-compiled") else
            "compiled" if method.endswith("compiled") or method == "auto" else "numpy")
    return steps, samples * _BYTES_PER_SAMPLE + 50e6, steps / _STEP_RATE[kind]


def _check(args, params) -> None:
    """Cross-option checks on the merged values (exit 2, naming the options)."""
    if not args.duration > args.tf:
        raise InvalidParameterError(
            f"--duration must exceed --tf (the residual vibration is measured after t_f), got "
            f"duration={args.duration!r} s, tf={args.tf!r} s; increase --duration")
    steps, mem, sec = estimate_track(args.method, args.dt, args.duration)
    library_solver(args.method, args.sample_time)   # a continuous-only integrator: exit 2
    check_budget(args, steps=steps, memory_bytes=mem, seconds=sec,
                 fix="increase --dt or shorten --duration")
    if args.method not in ("scipy", "dopri-compiled", "dop853-compiled"):
        w = math.sqrt(params.K / params.J_m + params.K / params.J_l)  # fastest plant mode
        if args.dt * w > _RK4_LIMIT:
            raise InvalidParameterError(
                f"--dt {args.dt!r} s is beyond the fixed-step RK4 stability limit "
                f"2√2/ω_max = {_RK4_LIMIT / w:.3g} s of this plant (ω_max = {w:.4g} rad/s from "
                f"--K, --Jm, --Jl); use --dt <= {_RK4_LIMIT / w / 4:.3g} s")


def _build(args):
    from flexjoint.control import FiniteTimeNTSMC, FixedTimeNTSMC
    from flexjoint.models.params import JointParams
    from flexjoint.trajectories import HOTP

    params = JointParams(K=args.K, J_m=args.Jm, J_l=args.Jl, Mgl=args.Mgl)
    if args.controller == "fixed-time":
        with warnings.catch_warnings():
            # the paper's own xi = 0.55 lies outside (0, 1/e): reported in the errata
            if math.isclose(args.xi, 0.55):
                warnings.simplefilter("ignore", DoubtfulSettingWarning)
            ctrl = FixedTimeNTSMC(alpha=args.alpha, xi=args.xi, T_e=args.Te, T_s=args.Ts,
                                  alpha_s=args.alpha_s, fe1=args.fe1,
                                  sample_time=args.sample_time)
    else:
        ctrl = FiniteTimeNTSMC(q1=args.q1, q2=args.q2, alpha1=args.alpha1, alpha2=args.alpha2,
                               kappa1=args.kappa1, kappa2=args.kappa2, omega=args.omega_sgn,
                               sample_time=args.sample_time)
    ref = HOTP(args.eps6, args.tf, deg(args.start), deg(args.goal))
    return params, ctrl, ref


def _track(args) -> int:
    from flexjoint.analysis import metrics
    from flexjoint.errors import check_finite_result
    from flexjoint.simulation import simulate

    if getattr(args, "animate", None):
        from flexjoint.presentation.animation import check_target

        check_target(args.animate)
    cfg = apply_config(args, "track")  # defaults < --config < explicit options, validated
    from flexjoint._io import refuse_foreign_folder

    for opt, f in (("--save", args.save), ("--plot", args.plot),
                   ("--animate", getattr(args, "animate", None))):
        if f and Path(f).parent.is_dir():  # before the run: never into another command's folder
            refuse_foreign_folder(Path(f).parent, "track", option=opt)
    params, ctrl, ref = _build(args)
    _check(args, params)
    from flexjoint.simulation.problem import nyquist_note

    note = nyquist_note(params, ctrl.sample_time)
    if note:
        print(f"flexjoint track: note: {note}", file=sys.stderr)
    solver = library_solver(args.method, ctrl.sample_time)
    if solver in ("auto", "rk4-zoh-compiled") and ctrl.sample_time > 0:
        from flexjoint.cli._compile_notice import compile_notice

        compile_notice("track")
    # every step is kept: the metrics (chattering index = total variation of u) are those of
    # the report's runs of the same scenario (experiments.reproduction, save_every = 1)
    save_every = 1
    res = simulate(params, ctrl, ref, t_span=(0.0, args.duration), dt=args.dt,
                   solver=solver, initial_condition=library_value("x0", args.x0),
                   feedforward="static" if args.gravity_compensation else "none",
                   save_every=save_every)
    m = metrics.tracking_metrics(res, args.tf, tol=args.tol)
    out = {
        **{k: m[k] for k in ("convergence_time_s", "reaching_time_s", "peak_control_input",
                             "peak_motor_torque_Nm", "residual_vibration_mean_rad",
                             "residual_vibration_amplitude_rad", "chattering_index", "iae")},
        "inputs": {
            "controller": args.controller, "gains": ctrl.to_dict(),
            "start_deg": args.start, "goal_deg": args.goal, "tf_s": args.tf, "eps6": args.eps6,
            "duration_s": args.duration, "dt_s": res.metadata["dt_s"], "tol_rad": args.tol,
            "method": args.method, "integrator": res.metadata.get("integrator", args.method),
            "sample_time_s": res.metadata["sample_time_s"],
            "x0": args.x0, "initial_condition_reading": res.metadata["initial_condition_reading"],
            "gravity_compensation": bool(args.gravity_compensation),
            "params": params.to_dict(),
            "output_resolution_s": res.metadata["dt_s"] * save_every,
        },
        "units": {"peak_control_input": "rad/s^2 (u = -tau_m/J_m)",
                  "chattering_index": "rad/s^2 (total variation of u, every step dt)",
                  "iae": "rad*s"},
    }
    for k, v in out.items():
        if isinstance(v, float):
            check_finite_result(k, v, hint="check the plant, gains and step")
    if args.save:
        out["saved"] = str(res.save(args.save))
    if args.plot:
        out["plot"] = str(_plot(res, args))
    if args.animate:
        from flexjoint.presentation.animation import animate_joint

        out["animation"] = str(animate_joint(
            res, args.animate, exaggerate=5.0,
            title=f"{args.controller} NTSMC, η0 = {args.start:g}° → ηf = {args.goal:g}°"))
    if args.save or args.plot:  # the resolved configuration next to every result
        from flexjoint.config import save_resolved

        for folder in dict.fromkeys(Path(f).parent for f in (args.save, args.plot) if f):
            save_resolved(folder, cfg)
    if args.json:
        emit_json(out)
    else:
        _print_human(out, sys.stdout)
    return EXIT_OK


def _fmt(v, unit=""):
    if v is None:
        return "never (within the simulated time)"
    return f"{v:.6g}{unit}"


def _print_human(out, stream) -> None:
    i = out["inputs"]
    stream.write(
        f"flexjoint track: {i['controller']} NTSMC, start = {i['start_deg']:g} deg -> "
        f"goal = {i['goal_deg']:g} deg, t_f = {i['tf_s']:g} s, {i['duration_s']:g} s, "
        f"{i['integrator']} dt = {i['dt_s']:g} s\n"
        f"  initial condition: {i['initial_condition_reading']}\n"
        f"  convergence time (|e1| < {i['tol_rad']:g} rad): "
        f"{_fmt(out['convergence_time_s'], ' s')}\n"
        f"  reaching time (|s| < {i['tol_rad']:g}):        {_fmt(out['reaching_time_s'], ' s')}\n"
        f"  peak |u|:        {_fmt(out['peak_control_input'], ' rad/s^2')}\n"
        f"  peak |tau_m|:    {_fmt(out['peak_motor_torque_Nm'], ' N*m')}\n"
        f"  residual E after t_f: mean {_fmt(out['residual_vibration_mean_rad'], ' rad')}, "
        f"amplitude {_fmt(out['residual_vibration_amplitude_rad'], ' rad')}\n"
        f"  chattering index: {_fmt(out['chattering_index'])}   IAE: {_fmt(out['iae'], ' rad*s')}\n"
    )
    for key in ("plot", "saved", "animation"):
        if key in out:
            stream.write(f"  wrote {out[key]}\n")


def _plot(res, args):
    import io
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from flexjoint._io import atomic_write_bytes

    path = Path(args.plot)
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in ("png", "svg", "pdf"):
        raise InvalidParameterError(
            f"--plot FILE must end in .png, .svg or .pdf, got {str(path)!r}")
    r2d = 180.0 / math.pi
    t = res.t
    fig, ax = plt.subplots(3, 2, figsize=(10, 9), sharex=True)
    ax = ax.ravel()
    ax[0].plot(t, res.reference[0] * r2d, "k--", label="reference ϑ̃")
    ax[0].plot(t, res.motor_angle * r2d, label="motor ϑ")
    ax[0].set_ylabel("(a) motor angle [deg]")
    ax[0].legend(loc="lower right")
    panels = [(res.E * r2d, "(b) residual vibration E = η − ϑ [deg]"),
              (res.e1 * r2d, "(c) position error e1 [deg]"),
              (res.e2 * r2d, "(d) velocity error e2 [deg/s]"),
              (res.u, "(e) control input u [rad/s²]"),
              (res.s, "(f) sliding variable s [rad/s]")]
    for a, (y, lab) in zip(ax[1:], panels, strict=True):
        a.plot(t, y)
        a.set_ylabel(lab)
    for a in ax:
        a.grid(True, alpha=0.3)
    for a in ax[-2:]:
        a.set_xlabel("time t [s]")
    ts = f", T_s = {args.Ts:g} s" if args.controller == "fixed-time" else ""
    fig.suptitle(f"{args.controller} NTSMC: η0 = {args.start:g}°, ηf = {args.goal:g}°{ts}")
    fig.tight_layout()
    buf = io.BytesIO()
    # deterministic bytes: fixed SVG ids, no creation dates
    meta = {"png": None, "svg": {"Date": None}, "pdf": {"CreationDate": None}}[fmt]
    with matplotlib.rc_context({"svg.hashsalt": "flexjoint-track"}):
        fig.savefig(buf, format=fmt, dpi=120, metadata=meta)
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())
