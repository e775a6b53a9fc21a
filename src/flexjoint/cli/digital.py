"""``flexjoint digital``: what does the §4.2 loop need on a real drive (issue 27, item 3).

Thin layer over :func:`flexjoint.studies.digital.run_digital_study`: sample rate × delay ×
encoder bits × sensing × friction, a table, a figure per axis (``--out``) and the one-line
answers.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from flexjoint.cli._common import EXIT_OK, emit_json, out_path
from flexjoint.errors import InvalidParameterError

__all__ = ["register"]


def _list(kind):
    def parse(text: str):
        try:
            vals = [kind(v) for v in text.split(",") if v.strip()]
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected a comma-separated list of {kind.__name__}s, got {text!r}") from None
        if not vals:
            raise argparse.ArgumentTypeError(f"expected at least one value, got {text!r}")
        return tuple(vals)      # a tuple: the parser reads a list as '--opt=--'
    return parse


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "digital",
        help="what the §4.2 loop needs on a drive: rate x delay x encoder x sensing x friction",
        description=(
            "The §4.2 fixed-time loop (single joint, HOTP 5° -> 45°) with a digital "
            "controller: sample rate x computation delay x encoder resolution x sensing "
            "(full state, motor encoder + observer) x motor friction, against the continuous "
            "loop. Prints the table and one answer line per sensing/friction/delay."))
    p.add_argument("--rates", type=_list(float), default=None, metavar="KHZ,...",
                   help="sample rates [kHz] (default 0.5,1,2,5,10)")
    p.add_argument("--delays", type=_list(int), default=None, metavar="D,...",
                   help="computation delays [samples] (default 0,1,2)")
    p.add_argument("--bits", type=_list(int), default=None, metavar="B,...",
                   help="encoder resolutions [bit] (default 12,14,17,20)")
    p.add_argument("--sensing", type=_list(str), default=None, metavar="S,...",
                   help="full and/or motor+observer (default both)")
    p.add_argument("--friction", type=_list(str), default=None, metavar="off,on",
                   help="motor friction off and/or on (default both)")
    p.add_argument("--observer", choices=("nonlinear", "luenberger"), default="nonlinear",
                   help="the link-state observer of motor+observer sensing (default nonlinear; "
                        "poles -10*omega*(1 ... 1.45) for the single joint, -3*omega*(1 ... "
                        "1.6) for planar2)")
    p.add_argument("--scenario", choices=("single", "planar2", "both"), default="both",
                   help="the §4.2 single joint, the planar2 move, or both (default)")
    p.add_argument("--duration", type=float, default=None,
                   help="run length [s] (default 5 for the single joint, 4 for planar2)")
    p.add_argument("--tolerance", type=float, default=0.10,
                   help="acceptance band around the continuous metrics (default 0.10)")
    p.add_argument("--out", type=out_path, default=None,
                   help="folder for digital.json, digital_table.md and one PNG per axis")
    p.add_argument("--json", action="store_true", help="print machine-readable JSON")
    p.set_defaults(handler=_run)


def _grid(args) -> dict:
    g = {}
    if args.rates is not None:
        bad = [r for r in args.rates if not (math.isfinite(r) and r > 0)]
        if bad:
            raise InvalidParameterError(f"--rates: a sample rate must be > 0 kHz, got {bad[0]!r}")
        g["rate_hz"] = tuple(1e3 * r for r in args.rates)
    if args.delays is not None:
        g["delay"] = tuple(args.delays)
    if args.bits is not None:
        g["bits"] = tuple(args.bits)
    if args.sensing is not None:
        for s in args.sensing:
            if s not in ("full", "motor+observer"):
                raise InvalidParameterError(
                    f"--sensing: {s!r} is not a sensing mode; use full and/or motor+observer")
        g["sensing"] = tuple(args.sensing)
    if args.friction is not None:
        for s in args.friction:
            if s not in ("off", "on"):
                raise InvalidParameterError(f"--friction: {s!r}; use off and/or on")
        g["friction"] = tuple(args.friction)
    return g


def _t(v: float) -> str:
    return "never" if math.isnan(v) else f"{v:.4g}"


def table_markdown(study) -> str:
    """The study's rows as a Markdown table (the metrics of simulation.reduce)."""
    c = study.continuous
    head = ("| rate [kHz] | delay | bits | sensing | friction | t_conv [s] | res. vib. [rad] | "
            "peak τ [N·m] | chattering [N·m] | diverged | within |\n"
            "|---|---|---|---|---|---|---|---|---|---|---|\n")
    lines = [f"| continuous | – | ∞ | full | off | {_t(c['convergence_time_s'])} | "
             f"{c['residual_rad']:.5g} | {c['peak_torque_Nm']:.5g} | "
             f"{c['chattering_Nm']:.4g} | no | – |"]
    for rate, m in study.ideal.items():
        lines.append(f"| {rate / 1e3:g} (ideal) | 0 | ∞ | full | off | "
                     f"{_t(m['convergence_time_s'])} | {m['residual_rad']:.5g} |"
                     f" {m['peak_torque_Nm']:.5g} | {m['chattering_Nm']:.4g} | "
                     f"{'yes' if m['diverged'] else 'no'} | – |")
    for r in study.rows:
        lines.append(
            f"| {r['rate_hz'] / 1e3:g} | {r['delay']} | {r['bits']} | {r['sensing']} | "
            f"{r['friction']} | {_t(r['convergence_time_s'])} | "
            f"{r['residual_rad']:.5g} | {r['peak_torque_Nm']:.5g} | "
            f"{r['chattering_Nm']:.4g} | {'yes' if r['diverged'] else 'no'} | "
            f"{'yes' if r['passes'] else 'no'} |")
    return head + "\n".join(lines) + "\n"


def _observer(kind: str, scale: float):
    from flexjoint.control.observer import LuenbergerObserver, NonlinearObserver

    return (LuenbergerObserver if kind == "luenberger" else NonlinearObserver)(scale=scale)


def _run(args) -> int:
    from flexjoint.cli._common import ensure_out_dir
    from flexjoint.studies.digital import (
        PLANAR2_OBSERVER_SCALE,
        run_digital_study,
        run_planar2_study,
    )

    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise InvalidParameterError(f"--duration must be > 0 s, got {args.duration!r}")
    if not (math.isfinite(args.tolerance) and 0 < args.tolerance < 10):
        raise InvalidParameterError(f"--tolerance must lie in (0, 10), got {args.tolerance!r}")
    grid = _grid(args)
    out = None if args.out is None else ensure_out_dir(args.out)
    studies = {}
    if args.scenario in ("single", "both"):
        studies["single"] = run_digital_study(grid=grid, duration=args.duration or 5.0,
                                              tolerance=args.tolerance,
                                              observer=_observer(args.observer, 10.0))
    if args.scenario in ("planar2", "both"):
        studies["planar2"] = run_planar2_study(
            grid=grid, duration=args.duration or 4.0, tolerance=args.tolerance,
            observer=_observer(args.observer, PLANAR2_OBSERVER_SCALE))
    data = {k: v.to_dict() for k, v in studies.items()}
    if out is not None:
        from flexjoint.presentation.plotting.digital import plot_digital_study

        figs = []
        for key, st in studies.items():
            name = "digital" if key == "single" else "digital_planar2"
            (out / f"{name}_table.md").write_text(table_markdown(st))
            figs += [str(p) for p in plot_digital_study(st, out, prefix=name)]
        (out / "digital.json").write_text(json.dumps(data, indent=1, default=str) + "\n")
        data["figures"] = figs
    if args.json:
        emit_json(data)
        return EXIT_OK
    w = sys.stdout.write
    for st in studies.values():
        w(f"## {st.settings['scenario']}\n\n")
        w(table_markdown(st))
        w("\n")
        for line in st.answers():
            w(line + "\n")
        w(f"\n{len(st.rows)} runs + {len(st.ideal)} ideal + 1 continuous in "
          f"{st.settings['wall_time_s']:.1f} s\n\n")
    if out is not None:
        w(f"wrote {out}/digital.json, the tables and {len(data['figures'])} figures\n")
    return EXIT_OK
