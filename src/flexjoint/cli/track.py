"""``flexjoint track``: the closed-loop tracking simulation of section 4.2.

Thin layer over :func:`flexjoint.simulate` and :mod:`flexjoint.analysis.metrics`. Angles on the
command line in degrees; results in SI units with the unit in every JSON key.
"""

from __future__ import annotations

import math
import sys
import warnings

from flexjoint.cli._common import (
    EXIT_OK,
    add_config_option,
    apply_config,
    deg,
    emit_json,
    explicit_options,
    finite_float,
)
from flexjoint.errors import DoubtfulSettingWarning, InvalidParameterError

__all__ = ["register"]

_CONTROLLERS = ("fixed-time", "finite-time")
_METHODS = ("auto", "rk4", "rk4-zoh", "scipy", "rk4-compiled", "rk4-zoh-compiled",
            "dopri-compiled")
_INITIAL = ("rest_at_zero", "on_reference")


def _lower(text: str) -> str:
    return text.strip().lower()


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "track",
        help="track the optimal HOTP with the fixed-time or finite-time NTSMC (section 4.2)",
        description=(
            "Simulate the flexible joint (eq. 2) with the fixed-time NTSMC (eqs. 49-54) or the "
            "finite-time NTSMC (eqs. 59-60) tracking the HOTP motor plan (eq. 58) and report "
            "convergence, reaching time, peak control, residual vibration, chattering and IAE. "
            "Initial condition (default): plant at rest at 0 rad, so e1(0) = eta0. Angles in "
            "degrees. The fixed-step RK4 integrator suits both controllers; 'scipy' (adaptive "
            "DOP853) is an accuracy reference for the fixed-time controller only (it crawls "
            "on the non-Lipschitz finite-time law)."),
    )
    p.add_argument("--controller", type=_lower, default="fixed-time",
                   metavar="{fixed-time,finite-time}", help="control law (default fixed-time)")
    p.add_argument("--eta0", type=finite_float, default=5.0, metavar="DEG",
                   help="reference start angle in degrees (default 5)")
    p.add_argument("--etaf", type=finite_float, default=45.0, metavar="DEG",
                   help="reference end angle in degrees (default 45)")
    p.add_argument("--Ts", type=finite_float, default=1.0, metavar="S",
                   help="fixed-time parameter T_s in s (> T_e; default 1)")
    p.add_argument("--Te", type=finite_float, default=0.3, metavar="S",
                   help="fixed-time parameter T_e in s (0 < T_e < T_s; default 0.3)")
    p.add_argument("--fe1", type=_lower, default="c1", metavar="{c1,literal}",
                   help="form of f(e1) in eq. 50: c1 (continuously differentiable, default) "
                        "or literal (as printed, discontinuous at |e1| = xi)")
    p.add_argument("--tf", type=finite_float, default=2.928, metavar="S",
                   help="plan duration t_f in s (default 2.928, eq. 58)")
    p.add_argument("--eps6", type=finite_float, default=4.2146e-3, metavar="X",
                   help="HOTP coefficient eps6 (default 4.2146e-3, eq. 58)")
    p.add_argument("--duration", type=finite_float, default=5.0, metavar="S",
                   help="simulated time in s (> t_f; default 5)")
    p.add_argument("--dt", type=finite_float, default=1e-4, metavar="S",
                   help="RK4 step in s (default 1e-4)")
    p.add_argument("--tol", type=finite_float, default=1e-3, metavar="RAD",
                   help="|e1| (and |s|) tolerance in rad for convergence/reaching times "
                        "(default 1e-3)")
    p.add_argument("--method", type=_lower, default="auto", metavar="{" + ",".join(_METHODS) + "}",
                   help="integrator: auto (default: compiled RK4 when supported, else numpy "
                        "RK4; identical results), rk4 (numpy), rk4-zoh (control sampled and "
                        "held each step: a digital controller), scipy (adaptive DOP853 "
                        "reference), rk4-compiled, rk4-zoh-compiled, dopri-compiled (adaptive; "
                        "fixed-time controller only)")
    p.add_argument("--initial-condition", type=_lower, default="rest_at_zero",
                   metavar="{rest_at_zero,on_reference}",
                   help="rest_at_zero: plant at rest at 0 rad, e1(0) = eta0 (the paper's "
                        "section 4.2 reading, default); on_reference: e1(0) = 0")
    p.add_argument("--gravity-compensation", action="store_true",
                   help="track theta_ref + (Mgl/K) sin(theta_ref) (eq. 18) instead of theta_ref")
    p.add_argument("--plot", metavar="FILE", default=None,
                   help="write the six panels of Figs. 9-12 (motor angle with reference, E, e1, "
                        "e2, u, s) to FILE (.png, .svg or .pdf)")
    p.add_argument("--save", metavar="FILE", default=None,
                   help="write the full time histories to FILE (.npz or .json)")
    p.add_argument("--json", action="store_true", help="print machine-readable JSON")
    add_config_option(p)
    p.set_defaults(handler=_track)


def _method_from_config(value: str) -> str:
    if value == "rk45":
        return "scipy"
    if value == "rk4":  # fixed-step RK4: compiled when supported (identical to numpy rk4)
        return "auto"
    raise InvalidParameterError(
        f"simulation.method {value!r} is not available for track; use 'rk4' (fixed step) or "
        "'rk45' (adaptive scipy reference)")


_CONFIG_MAP = {
    "trajectory.eps6": "eps6",
    "trajectory.tf": "tf",
    "trajectory.eta0_deg": "eta0",
    "trajectory.etaf_deg": "etaf",
    "controller.kind": ("controller", lambda v: v.replace("_", "-"),
                        lambda v: v.replace("-", "_")),
    "controller.Ts": "Ts",
    "controller.Te": "Te",
    "simulation.dt": "dt",
    "simulation.duration": "duration",
}


def _check_choices(args) -> None:
    if args.controller not in _CONTROLLERS:
        raise InvalidParameterError(
            f"--controller must be one of {', '.join(_CONTROLLERS)}, got {args.controller!r}")
    if args.method not in _METHODS:
        raise InvalidParameterError(
            f"--method must be one of {', '.join(_METHODS)}, got {args.method!r}")
    if args.initial_condition not in _INITIAL:
        raise InvalidParameterError(
            f"--initial-condition must be one of {', '.join(_INITIAL)}, got "
            f"{args.initial_condition!r}")
    if args.fe1 not in ("c1", "literal"):
        raise InvalidParameterError(f"--fe1 must be one of c1, literal, got {args.fe1!r}")
    for name in ("tf", "duration", "dt", "tol", "Ts", "Te"):
        v = getattr(args, name)
        if not v > 0:
            raise InvalidParameterError(f"--{name} must be > 0, got {v!r}; pass a positive value")
    if args.controller == "fixed-time" and not args.Ts > args.Te:
        raise InvalidParameterError(
            f"--Ts must be > --Te (Assumption 3: T_s > T_e > 0), got Ts={args.Ts!r} s, "
            f"Te={args.Te!r} s; increase --Ts or decrease --Te")


def _build(args, cfg):
    from flexjoint.control import FiniteTimeNTSMC, FixedTimeNTSMC
    from flexjoint.models.params import JointParams
    from flexjoint.trajectories import HOTP

    _check_choices(args)
    if not args.duration > args.tf:
        raise InvalidParameterError(
            f"--duration must exceed --tf (the residual vibration is measured after t_f), got "
            f"duration={args.duration!r} s, tf={args.tf!r} s; increase --duration")
    if not args.dt < args.duration:
        raise InvalidParameterError(
            f"--dt must be < --duration, got dt={args.dt!r} s, duration={args.duration!r} s")
    plant = cfg.get("plant", {})
    params = JointParams(**plant) if plant else JointParams.paper()
    c = cfg.get("controller", {})
    if args.controller == "fixed-time":
        with warnings.catch_warnings():
            # the paper's own xi = 0.55 lies outside (0, 1/e): reported in the errata
            if math.isclose(c.get("xi", 0.55), 0.55):
                warnings.simplefilter("ignore", DoubtfulSettingWarning)
            ctrl = FixedTimeNTSMC(alpha=c.get("alpha", 0.6), xi=c.get("xi", 0.55),
                                  T_e=args.Te, T_s=args.Ts, alpha_s=c.get("alpha_s", 0.1),
                                  fe1=args.fe1)
    else:
        ctrl = FiniteTimeNTSMC(q1=c.get("q1", 70.0), q2=c.get("q2", 90.0),
                               alpha1=c.get("alpha1", 0.2), alpha2=c.get("alpha2", 0.3),
                               kappa1=c.get("kappa1", 3.0), kappa2=c.get("kappa2", 1.0),
                               omega=c.get("omega_sgn", 30.0))
    ref = HOTP(args.eps6, args.tf, deg(args.eta0), deg(args.etaf))
    return params, ctrl, ref


def _track(args) -> int:
    from flexjoint.analysis import metrics
    from flexjoint.simulation import simulate

    _check_choices(args)                 # command-line spelling first, then the config file
    cfg = apply_config(args, "track", _CONFIG_MAP)
    if "method" not in explicit_options(args) and "method" in cfg.get("simulation", {}):
        # config names: rk4 / rk45 (no rk4-zoh there)
        args.method = _method_from_config(cfg["simulation"]["method"])
    params, ctrl, ref = _build(args, cfg)
    save_every = max(1, int(round(1e-3 / args.dt)))     # 1 ms output resolution
    res = simulate(params, ctrl, ref, t_span=(0.0, args.duration), dt=args.dt,
                   method=args.method, initial_condition=args.initial_condition,
                   feedforward="static" if args.gravity_compensation else "none",
                   save_every=save_every)
    m = metrics.tracking_metrics(res, args.tf, tol=args.tol)
    out = {
        **{k: m[k] for k in ("convergence_time_s", "reaching_time_s", "peak_control_input",
                             "peak_motor_torque_Nm", "residual_vibration_mean_rad",
                             "residual_vibration_amplitude_rad", "chattering_index", "iae")},
        "inputs": {
            "controller": args.controller, "gains": ctrl.to_dict(),
            "eta0_deg": args.eta0, "etaf_deg": args.etaf, "tf_s": args.tf, "eps6": args.eps6,
            "duration_s": args.duration, "dt_s": res.metadata["dt_s"], "tol_rad": args.tol,
            "method": args.method, "initial_condition": args.initial_condition,
            "initial_condition_reading": res.metadata["initial_condition_reading"],
            "gravity_compensation": args.gravity_compensation, "params": params.to_dict(),
            "output_resolution_s": res.metadata["dt_s"] * save_every,
        },
        "units": {"peak_control_input": "rad/s^2 (u = -tau_m/J_m)",
                  "chattering_index": "rad/s^2 (total variation of u at the output resolution)",
                  "iae": "rad*s"},
    }
    if args.save:
        out["saved"] = str(res.save(args.save))
    if args.plot:
        out["plot"] = str(_plot(res, args))
    if args.save or args.plot:  # the resolved configuration next to every result
        from pathlib import Path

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
        f"flexjoint track: {i['controller']} NTSMC, eta0 = {i['eta0_deg']:g} deg -> "
        f"etaf = {i['etaf_deg']:g} deg, t_f = {i['tf_s']:g} s, {i['duration_s']:g} s, "
        f"{i['method']} dt = {i['dt_s']:g} s\n"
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
    for key in ("plot", "saved"):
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
    fig.suptitle(f"{args.controller} NTSMC: η0 = {args.eta0:g}°, ηf = {args.etaf:g}°{ts}")
    fig.tight_layout()
    buf = io.BytesIO()
    # deterministic bytes: fixed SVG ids, no creation dates
    meta = {"png": None, "svg": {"Date": None}, "pdf": {"CreationDate": None}}[fmt]
    with matplotlib.rc_context({"svg.hashsalt": "flexjoint-track"}):
        fig.savefig(buf, format=fmt, dpi=120, metadata=meta)
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())
