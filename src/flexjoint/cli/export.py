"""``flexjoint export-c``: write a tracking law as self-contained C99 for a drive (issue 27).

Thin layer over :func:`flexjoint.codegen.export_c`: builds the controller, plan and model from
the options ``track`` spells the same way, writes ``<prefix>_law.h``, ``<prefix>_law.c``, a
timing harness ``<prefix>_timing.c`` and ``export.json`` into ``--out``, and (when a C compiler
is found) compiles the law and reports the measured time per ``step`` on this CPU.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

from flexjoint.cli._common import EXIT_OK, add_concept, deg, emit_json, finite_float, out_path
from flexjoint.errors import DoubtfulSettingWarning, InvalidParameterError

__all__ = ["register", "find_compiler", "compile_c", "CompileError", "measure_step_time"]

#: controller -> its gain options (dest names), for "option of the other controller" errors
_GAINS = {
    "fixed-time": ("alpha", "xi", "Te", "Ts", "alpha_s", "fe1"),
    "finite-time": ("q1", "q2", "alpha1", "alpha2", "kappa1", "kappa2", "omega_sgn"),
    "pd-feedforward": ("stiffness_ratio", "zeta", "feedforward"),
}
#: the 2 kHz period the issue's timing target is stated against [s]
_TARGET_PERIOD_S = 5e-4
_CFLAGS = ("-O2", "-std=c99")


class CompileError(RuntimeError):
    """The C compiler rejected a source; ``first_error`` is its first error line."""

    def __init__(self, command, stderr: str):
        lines = [ln for ln in stderr.splitlines() if re.search(r"\berror\b:", ln)] or \
            stderr.splitlines() or ["(no output)"]
        self.first_error = lines[0].strip()
        self.stderr = stderr
        super().__init__(f"{' '.join(map(str, command))} failed: {self.first_error}")


def find_compiler() -> str | None:
    """The C compiler: ``$CC`` if set (and found), else ``cc`` on the PATH; None if absent."""
    cc = os.environ.get("CC", "").strip()
    return shutil.which(cc) if cc else shutil.which("cc")


def compile_c(sources, output, *, shared: bool = False, cc: str | None = None,
              extra=()) -> Path:
    """Compile ``sources`` to ``output`` with ``cc -O2 -std=c99 [-fPIC -shared] ... -lm``.

    Raises :class:`CompileError` (with the compiler's first error line) on failure.
    """
    cc = cc or find_compiler()
    if cc is None:
        raise CompileError(["cc"], "error: no C compiler found (set CC or install cc)")
    cmd = [cc, *_CFLAGS, *(("-fPIC", "-shared") if shared else ()), *extra,
           *map(str, sources), "-o", str(output), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise CompileError(cmd, proc.stderr or proc.stdout)
    return Path(output)


def measure_step_time(law, *, cc: str | None = None, calls: int = 1_000_000) -> dict:
    """Compile the timing harness with the law and run it: ``{median_ns, min_ns, calls}``."""
    from flexjoint.codegen import timing_harness_c

    with tempfile.TemporaryDirectory(prefix="flexjoint-export-") as tmp:
        d = Path(tmp)
        for name, text in law.files().items():
            (d / name).write_text(text)
        (d / "timing.c").write_text(timing_harness_c(law, calls=calls))
        exe = compile_c([d / "timing.c", d / law.source_name], d / "timing", cc=cc)
        proc = subprocess.run([str(exe)], capture_output=True, text=True, check=True,
                              timeout=120)
    fields = dict(kv.split("=", 1) for kv in proc.stdout.split())
    return {"median_ns": float(fields["median_ns"]), "min_ns": float(fields["min_ns"]),
            "calls": int(fields["calls"])}


def measure_observer_time(law, observer, *, cc: str | None = None,
                          calls: int = 1_000_000) -> dict:
    """Compile the observer's timing harness with the law and the observer and run it:
    ``{median_ns, min_ns, sample_median_ns, calls}`` (the observer's update alone, and the
    update followed by the law's step)."""
    from flexjoint.codegen.c_observer import observer_timing_harness_c

    with tempfile.TemporaryDirectory(prefix="flexjoint-export-") as tmp:
        d = Path(tmp)
        for name, text in {**law.files(), **observer.files()}.items():
            (d / name).write_text(text)
        (d / "timing.c").write_text(observer_timing_harness_c(law, observer, calls=calls))
        exe = compile_c([d / "timing.c", d / law.source_name, d / observer.source_name],
                        d / "timing", cc=cc)
        proc = subprocess.run([str(exe)], capture_output=True, text=True, check=True,
                              timeout=240)
    fields = dict(kv.split("=", 1) for kv in proc.stdout.split())
    return {"median_ns": float(fields["median_ns"]), "min_ns": float(fields["min_ns"]),
            "sample_median_ns": float(fields["sample_median_ns"]),
            "calls": int(fields["calls"])}


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "export-c",
        help="write the fixed-time, finite-time or pd-feedforward law as C99 for a drive",
        description=(
            "Write the tracking law with its plan and model as a self-contained C99 header and "
            "source (only <math.h>, no allocation, state in one struct): init, step(state, "
            "measurement, t) -> torque, called once per sample period. Options are spelled as "
            "in 'flexjoint track' (angles in degrees). With a C compiler (CC or cc) the law is "
            "compiled and the time per step is measured (median of 10^6 calls); see "
            "docs/digital.md."))
    a = p.add_argument
    add_concept(p, "controller", values=tuple(_GAINS), default="fixed-time",
      help="the law: fixed-time (eqs. 49-54), finite-time (eqs. 59-60) or pd-feedforward "
           "(motor PD + the plan's exact feed-forward torque) (default fixed-time)")
    for flag, dest, default, unit in (("--K", "K", 120.0, "N·m/rad"), ("--Jm", "Jm", 10.0, "kg·m²"),
                                      ("--Jl", "Jl", 8.0, "kg·m²"), ("--Mgl", "Mgl", 10.0, "N·m")):
        a(flag, dest=dest, type=finite_float, default=default,
          help=f"model parameter [{unit}] (default {default:g}, Table 1)")
    add_concept(p, "plan", values=("hotp", "quintic", "cubic"), default="hotp",
                help="plan family (default hotp; eps6 applies to hotp only)")
    a("--eps6", type=finite_float, default=None, help="HOTP coefficient ε6 (default 4.2146e-3)")
    a("--tf", type=finite_float, default=2.928, help="plan duration t_f [s] (default 2.928)")
    add_concept(p, "start", default=5.0, help="start angle [deg] (default 5)")
    add_concept(p, "goal", default=45.0, help="goal angle [deg] (default 45)")
    for flag, dest, default in (("--alpha", "alpha", 0.6), ("--xi", "xi", 0.55),
                                ("--Te", "Te", 0.3), ("--Ts", "Ts", 1.0),
                                ("--alpha-s", "alpha_s", 0.1)):
        a(flag, dest=dest, type=finite_float, default=None,
          help=f"fixed-time gain (default {default:g})")
    a("--fe1", choices=("c1", "literal"), default=None,
      help="fixed-time form of f(e1) in eq. 50 (default c1)")
    for flag, dest, default in (("--q1", "q1", 70.0), ("--q2", "q2", 90.0),
                                ("--alpha1", "alpha1", 0.2), ("--alpha2", "alpha2", 0.3),
                                ("--kappa1", "kappa1", 3.0), ("--kappa2", "kappa2", 1.0),
                                ("--omega-sgn", "omega_sgn", 30.0)):
        a(flag, dest=dest, type=finite_float, default=None,
          help=f"finite-time gain (default {default:g})")
    a("--stiffness-ratio", type=finite_float, default=None,
      help="pd-feedforward: K_p = ratio·K (default 10)")
    a("--zeta", type=finite_float, default=None,
      help="pd-feedforward: damping ratio of the motor mode (default 0.7)")
    add_concept(p, "feedforward", help="pd-feedforward: the motor reference from the link plan "
                                       "(default exact)")
    a("--gravity-compensation", action="store_true",
      help="NTSMC: track plan + (Mgl/K) sin plan (eq. 18), as 'track --gravity-compensation'")
    a("--sample-time", type=finite_float, default=None, metavar="S",
      help="sample period of the drive [s] (default: the controller's sample_time, else "
           "5e-4 = 2 kHz)")
    a("--prefix", default="fj", help="C identifier prefix (default fj)")
    a("--observer", choices=("none", "luenberger", "nonlinear"), default="none",
      help="also write <prefix>_observer.h/.c: the link-state observer for a drive with only "
           "a motor encoder (NTSMC laws; docs/digital.md)")
    a("--observer-scale", type=finite_float, default=10.0, metavar="S",
      help="observer poles -S*omega*(1, 1.15, 1.3, 1.45), omega the model's two-mass mode "
           "(default 10)")
    a("--out", type=out_path, required=True, metavar="DIR", help="output folder")
    a("--force", action="store_true", help="write into a non-empty folder (overwrites)")
    a("--no-benchmark", action="store_true",
      help="do not compile and time the law (default: time it when a C compiler exists)")
    a("--json", action="store_true", help="print machine-readable JSON")
    p.set_defaults(handler=_export)


def _build(args):
    from flexjoint.control import FiniteTimeNTSMC, FixedTimeNTSMC
    from flexjoint.models.params import JointParams
    from flexjoint.trajectories import HOTP
    from flexjoint.trajectories.polynomial import Cubic, quintic

    for ctrl, names in _GAINS.items():
        if ctrl == args.controller:
            continue
        for n in names:
            if getattr(args, n) is not None:
                raise InvalidParameterError(
                    f"--{n.replace('_', '-')} is a {ctrl} option, not one of --controller "
                    f"{args.controller}; drop it or choose --controller {ctrl}")
    if args.plan != "hotp" and args.eps6 is not None:
        raise InvalidParameterError(
            f"--eps6 applies to --plan hotp only, got --plan {args.plan}")
    if args.gravity_compensation and args.controller == "pd-feedforward":
        raise InvalidParameterError(
            "--gravity-compensation is an NTSMC option; pd-feedforward takes "
            "--feedforward exact|static|none")
    params = JointParams(K=args.K, J_m=args.Jm, J_l=args.Jl, Mgl=args.Mgl)
    start, end = deg(args.start), deg(args.goal)
    if args.plan == "hotp":
        plan = HOTP(4.2146e-3 if args.eps6 is None else args.eps6, args.tf, start, end)
    elif args.plan == "quintic":
        plan = quintic(args.tf, start, end)
    else:
        plan = Cubic(args.tf, start, end)
    g = lambda name, default: default if getattr(args, name) is None else getattr(args, name)  # noqa: E731
    if args.controller == "fixed-time":
        with warnings.catch_warnings():
            if math.isclose(g("xi", 0.55), 0.55):   # the paper's own xi (see the errata)
                warnings.simplefilter("ignore", DoubtfulSettingWarning)
            ctrl = FixedTimeNTSMC(alpha=g("alpha", 0.6), xi=g("xi", 0.55), T_e=g("Te", 0.3),
                                  T_s=g("Ts", 1.0), alpha_s=g("alpha_s", 0.1),
                                  fe1=g("fe1", "c1"))
        return ctrl, plan, params, "static" if args.gravity_compensation else "none"
    if args.controller == "finite-time":
        ctrl = FiniteTimeNTSMC(q1=g("q1", 70.0), q2=g("q2", 90.0), alpha1=g("alpha1", 0.2),
                               alpha2=g("alpha2", 0.3), kappa1=g("kappa1", 3.0),
                               kappa2=g("kappa2", 1.0), omega=g("omega_sgn", 30.0))
        return ctrl, plan, params, "static" if args.gravity_compensation else "none"
    from flexjoint.control.pd_feedforward import MotorPDFeedforward
    from flexjoint.models.arm import ElasticJointArm
    from flexjoint.trajectories.arm_feedforward import ArmMotorReference
    from flexjoint.trajectories.joint_space import JointSpacePlan

    arm = ElasticJointArm.single_joint(params)
    mref = ArmMotorReference(arm, JointSpacePlan([plan]), g("feedforward", "exact"))
    ctrl = MotorPDFeedforward.for_arm(arm, mref, stiffness_ratio=g("stiffness_ratio", 10.0),
                                      zeta=g("zeta", 0.7))
    return ctrl, mref, arm, "none"


def _check_out(folder: Path, force: bool) -> Path:
    from flexjoint._io import refuse_foreign_folder
    from flexjoint.cli._common import ensure_out_dir

    if folder.is_dir():
        if not os.access(folder, os.W_OK | os.X_OK):
            raise InvalidParameterError(
                f"--out {str(folder)!r} is not writable; choose a writable folder")
        refuse_foreign_folder(folder, "export-c")
        if any(folder.iterdir()) and not force:
            raise InvalidParameterError(
                f"--out {str(folder)!r} is not empty; choose an empty or new folder, or pass "
                "--force to overwrite")
    return ensure_out_dir(folder)


def _export(args) -> int:
    from flexjoint._io import atomic_write_text
    from flexjoint.codegen import export_c, timing_harness_c

    ctrl, ref, model, ff = _build(args)
    T = args.sample_time
    if T is not None and hasattr(ctrl, "with_sample_time"):   # the controller carries it
        ctrl = ctrl.with_sample_time(T)
    if T is None and getattr(ctrl, "sample_time", None) in (None, 0, 0.0):
        T = _TARGET_PERIOD_S
    note = None
    if args.sample_time is None and T is not None:
        note = f"default {_TARGET_PERIOD_S:g} s (2 kHz; the controller has no sample_time)"
    law = export_c(ctrl, ref, model, sample_time=T, feedforward=ff, prefix=args.prefix,
                   sample_time_note=note)
    observer = _observer(args, model, law)          # issue 27: the observer, if asked for
    out_dir = _check_out(args.out, args.force)
    written = []
    files = {**law.files(), f"{law.prefix}_timing.c": timing_harness_c(law)}
    if observer is not None:
        from flexjoint.codegen.c_observer import observer_timing_harness_c

        files.update(observer.files())
        files[f"{observer.prefix}_observer_timing.c"] = observer_timing_harness_c(law, observer)
    for name, text in files.items():
        written.append(str(atomic_write_text(out_dir / name, text)))
    timing = None
    note = None
    if args.no_benchmark:
        note = "not measured (--no-benchmark)"
    elif find_compiler() is None:
        note = "not measured: no C compiler (set CC or install cc)"
    else:
        t = measure_step_time(law)
        timing = {**t, "fraction_of_sample_period": t["median_ns"] * 1e-9 / law.sample_time,
                  "fraction_of_2kHz_period": t["median_ns"] * 1e-9 / _TARGET_PERIOD_S,
                  "cflags": " ".join(_CFLAGS)}
    obs_timing = None
    if timing is not None and observer is not None:
        ot = measure_observer_time(law, observer)
        obs_timing = {**ot,
                      "fraction_of_sample_period": ot["median_ns"] * 1e-9 / law.sample_time,
                      "fraction_of_2kHz_period": ot["median_ns"] * 1e-9 / _TARGET_PERIOD_S,
                      "sample_fraction_of_sample_period":
                          ot["sample_median_ns"] * 1e-9 / law.sample_time,
                      "sample_fraction_of_2kHz_period":
                          ot["sample_median_ns"] * 1e-9 / _TARGET_PERIOD_S}
    out = {"controller": law.controller, "files": written, "sample_time_s": law.sample_time,
           "sample_time_source": law.sample_time_source, "n_states": law.n_states,
           "description": law.description, "step_timing": timing,
           "step_timing_note": note,
           "observer": None if observer is None else {**observer.design.to_dict(),
                                                       "substeps": observer.substeps,
                                                       "update_timing": obs_timing}}
    written.append(str(atomic_write_text(out_dir / "export.json",
                                         json.dumps(out, indent=2, sort_keys=True) + "\n")))
    out["files"] = written
    if args.json:
        emit_json(out)
        return EXIT_OK
    w = sys.stdout.write
    w(f"flexjoint export-c: {law.controller} law, sample period {law.sample_time:g} s "
      f"({law.sample_time_source})\n")
    for f in written:
        w(f"  wrote {f}\n")
    if timing:
        w(f"  step: {timing['median_ns']:.1f} ns per call (median of {timing['calls']} calls, "
          f"{' '.join(_CFLAGS)}) = {100 * timing['fraction_of_sample_period']:.4f} % of the "
          f"sample period, {100 * timing['fraction_of_2kHz_period']:.4f} % of a 2 kHz period\n")
        if timing["fraction_of_2kHz_period"] > 0.01:
            w("  note: above 1 % of a 2 kHz period on this CPU; check the drive's CPU budget\n")
    else:
        w(f"  step timing: {note}\n")
    if observer is not None:
        w(f"  observer: {observer.design.describe()}\n")
    if obs_timing:
        w(f"  observer update: {obs_timing['median_ns']:.1f} ns per call (median of "
          f"{obs_timing['calls']} calls) = {100 * obs_timing['fraction_of_sample_period']:.4f} % "
          f"of the sample period; update + step {obs_timing['sample_median_ns']:.1f} ns = "
          f"{100 * obs_timing['sample_fraction_of_sample_period']:.4f} % of the sample period, "
          f"{100 * obs_timing['sample_fraction_of_2kHz_period']:.4f} % of a 2 kHz period\n")
        if obs_timing["sample_fraction_of_2kHz_period"] > 0.01:
            w("  note: observer + law above 1 % of a 2 kHz period on this CPU\n")
    return EXIT_OK


def _observer(args, model, law):
    """The exported observer of ``--observer`` (None for 'none')."""
    if args.observer == "none":
        return None
    from flexjoint.codegen.c_observer import export_observer_c
    from flexjoint.control.observer import LuenbergerObserver, NonlinearObserver
    from flexjoint.models.params import JointParams
    from flexjoint.simulation.problem import fastest_mode, substeps_for

    if not isinstance(model, JointParams):
        raise InvalidParameterError(
            f"--observer {args.observer} exports the single joint's observer for the NTSMC "
            f"laws; --controller {args.controller} is not one of them")
    cls = LuenbergerObserver if args.observer == "luenberger" else NonlinearObserver
    spec = cls(scale=args.observer_scale)
    m = substeps_for(law.sample_time, fastest_mode(model))
    return export_observer_c(spec, model, law.sample_time, substeps=m, prefix=args.prefix)
