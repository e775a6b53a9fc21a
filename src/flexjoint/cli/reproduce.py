"""``flexjoint reproduce``: every simulation figure of the paper, its data and a report.

Writes into ``--out`` (default ``./flexjoint-reproduction``): one figure per paper figure
(Figs. 3-12) and the fixed-time property figure in ``--format`` (png, svg or pdf), the
CSV data behind each, ``claims.csv`` (the claims table), ``summary.json`` (every number
the report quotes) and a self-contained ``report.html`` (figures embedded, opens
offline). Progress goes to stderr on a terminal unless ``--quiet``.
"""

from __future__ import annotations

import csv
import io
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from flexjoint._io import atomic_write_bytes, atomic_write_json, atomic_write_text, json_default
from flexjoint.cli._common import (
    EXIT_OK,
    add_config_option,
    emit_json,
    ensure_out_dir,
    explicit_options,
    finite_float,
)
from flexjoint.errors import InvalidParameterError, check_positive

__all__ = ["register", "write_reproduction"]

_FORMATS = ("png", "svg", "pdf")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "reproduce",
        help="regenerate every simulation figure of the paper with a claims-vs-measured report",
        description=(
            "Regenerate the paper's simulation figures (Figs. 3-12) and the fixed-time "
            "property figure, the CSV data behind them, summary.json and a self-contained "
            "report.html with the claims table (paper value, flexjoint value, verdict)."),
    )
    p.add_argument("--out", default="flexjoint-reproduction", metavar="DIR",
                   help="output folder (default ./flexjoint-reproduction; created if missing)")
    p.add_argument("--format", default="png", metavar="{png,svg,pdf}", dest="fmt",
                   type=lambda s: s.strip().lower(),
                   help="figure file format (default png; the report always embeds PNG)")
    p.add_argument("--quick", action="store_true",
                   help="coarser time step, shorter sweeps (for tests and smoke runs)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.add_argument("--seed", type=int, default=2024, metavar="N",
                   help="seed of the PSO run (default 2024; recorded in the report)")
    p.add_argument("--link-length", type=finite_float, default=None, metavar="M",
                   dest="link_length",
                   help="link length in metres: converts the paper's millimetre claims "
                        "(tip displacement = L × link angle)")
    p.add_argument("--no-beyond", action="store_true",
                   help="skip the 'beyond the paper' section")
    p.add_argument("--json", action="store_true",
                   help="print a JSON index of the written files and the verdict counts")
    add_config_option(p)
    p.set_defaults(handler=_reproduce)


#: config-file key -> ReproductionConfig field ([plant] goes to JointParams)
_CONFIG_FIELDS = {
    ("pso", "seed"): "seed", ("pso", "particles"): "pso_particles",
    ("pso", "iterations"): "pso_iterations",
    ("controller", "alpha"): "alpha", ("controller", "xi"): "xi", ("controller", "Te"): "T_e_s",
    ("controller", "alpha_s"): "alpha_s", ("controller", "q1"): "q1", ("controller", "q2"): "q2",
    ("controller", "alpha1"): "alpha1", ("controller", "alpha2"): "alpha2",
    ("controller", "kappa1"): "kappa1", ("controller", "kappa2"): "kappa2",
    ("controller", "omega_sgn"): "omega_sgn",
    ("simulation", "dt"): "dt_s", ("simulation", "duration"): "t_end_s",
}
#: keys the reproduction cannot honour: the paper fixes them (or no option exists)
_FIXED_BY_PAPER = {
    "trajectory": "the paper fixes the plans of every figure (eqs. 56, 58, Table 2)",
    ("controller", "kind"): "reproduce always compares both controllers",
    ("controller", "Ts"): "the paper's scenarios use T_s = 1 s and 2 s (Figs. 9-12)",
    ("pso", "eps6_bounds"): "the paper's search box 0 <= ε6 <= 1, 0 < t_f <= 5 s is used",
    ("pso", "tf_bounds"): "the paper's search box 0 <= ε6 <= 1, 0 < t_f <= 5 s is used",
    ("pso", "w_max"): "the paper's PSO schedule (w 0.8 -> 0.4, c1 = c2 = 2) is used",
    ("pso", "w_min"): "the paper's PSO schedule (w 0.8 -> 0.4, c1 = c2 = 2) is used",
    ("pso", "c1"): "the paper's PSO schedule (w 0.8 -> 0.4, c1 = c2 = 2) is used",
    ("pso", "c2"): "the paper's PSO schedule (w 0.8 -> 0.4, c1 = c2 = 2) is used",
}


def _read_config(args) -> tuple[dict, dict | None, dict]:
    """(ReproductionConfig overrides, [plant] values or None, the file's values)."""
    from flexjoint.config import load_config

    if getattr(args, "config", None) is None:
        return {}, None, {}
    cfg = load_config(args.config, "reproduce")
    overrides: dict = {}
    plant = None
    for section, table in cfg.items():
        for key, value in table.items():
            why = _FIXED_BY_PAPER.get(section) or _FIXED_BY_PAPER.get((section, key))
            if section == "simulation" and key == "method":
                if value == "rk4":  # continuous control in the RK4 stages as the primary run
                    overrides["method"] = "rk4"
                    continue
                why = ("reproduce integrates with rk4-zoh (sampled control) or rk4, each "
                       "cross-checked with the other")
            if why:
                raise InvalidParameterError(
                    f"[{section}] {key} cannot be set for 'reproduce': {why}; remove it from "
                    f"{args.config!r} (use 'flexjoint track' or 'flexjoint optimize' to vary it)")
            if section == "plant":
                plant = {**(plant or {}), key: value}
                continue
            overrides[_CONFIG_FIELDS[(section, key)]] = value
    if "seed" in explicit_options(args):
        overrides.pop("seed", None)
    return overrides, plant, cfg


class _Progress:
    """One self-overwriting stderr line, only on a terminal."""

    def __init__(self, enabled: bool):
        self.enabled = enabled and sys.stderr.isatty()
        self.t0 = time.perf_counter()

    def __call__(self, stage: str, fraction: float) -> None:
        if self.enabled:
            el = time.perf_counter() - self.t0
            sys.stderr.write(f"\r\x1b[2K[{fraction:4.0%}] {el:5.1f} s  {stage}")
            sys.stderr.flush()

    def done(self) -> None:
        if self.enabled:
            sys.stderr.write("\r\x1b[2K")
            sys.stderr.flush()


def _csv_bytes(cols: dict[str, np.ndarray]) -> bytes:
    names = list(cols)
    arrs = [np.asarray(cols[n], dtype=float).ravel() for n in names]
    n = {a.size for a in arrs}
    if len(n) != 1:
        raise InvalidParameterError(f"CSV columns differ in length: {sorted(n)}")
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(names)
    for row in zip(*arrs, strict=True):
        w.writerow(["" if not math.isfinite(v) else f"{v:.10g}" for v in row])
    return buf.getvalue().encode("utf-8")


def _check_finite(obj, path: str = "summary") -> None:
    """Every number of the summary must be finite (None marks 'not reached')."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            _check_finite(v, f"{path}.{k}")
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            _check_finite(v, f"{path}[{i}]")
    elif isinstance(obj, float) and not math.isfinite(obj):
        raise ValueError(f"non-finite number at {path}: {obj!r}")


def _beyond(quick: bool, seed: int):
    """The 'beyond the paper' summary of flexjoint.experiments.beyond, JSON-ready.

    An extension must not take the paper's reproduction down with it: a failure is
    returned as ``{"error": ...}`` and shown as such in the report and summary.json.
    """
    try:
        from flexjoint.experiments.beyond import beyond_summary
    except ImportError as exc:
        return {"error": f"flexjoint.experiments.beyond is not available ({exc})"}
    try:
        res = beyond_summary(quick=quick, seed=seed)
    except Exception as exc:  # noqa: BLE001 - reported, not hidden
        return {"error": f"beyond_summary failed: {type(exc).__name__}: {exc}"}
    d = res.to_dict() if hasattr(res, "to_dict") else res
    try:
        d = json.loads(json.dumps(d, default=json_default))
        _check_finite(d, "beyond")
    except (TypeError, ValueError) as exc:
        return {"error": f"beyond_summary returned unusable data: {exc}"}
    return d


def write_reproduction(out: str | Path, *, fmt: str = "png", quick: bool = False,
                       seed: int = 2024, link_length_m: float | None = None,
                       beyond: bool = True, progress=None, overrides: dict | None = None,
                       plant: dict | None = None, config_file: str | None = None) -> dict:
    """Run the reproduction and write every file into ``out``; return the file index.

    ``overrides`` are further :class:`ReproductionConfig` fields, ``plant`` changes to
    :meth:`JointParams.paper` (both from ``--config``; ``config_file`` is recorded).
    Returns ``{"out": str, "files": [...], "verdicts": {...}, "run_time_s": float}``.
    """

    if fmt not in _FORMATS:
        raise InvalidParameterError(
            f"--format must be one of {', '.join(_FORMATS)}, got {fmt!r}; pick png, svg or pdf")
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise InvalidParameterError(f"--seed must be an integer >= 0, got {seed!r}")
    if link_length_m is not None:
        link_length_m = check_positive("--link-length", link_length_m, unit="m")
    out = ensure_out_dir(out, "--out")  # exit 2 for a file, an unwritable or bad path
    from flexjoint._io import staged_folder

    # the folder holds one reproduction: another seed/setting is written into a fresh
    # staging folder and swapped in at the end (never a mix), another command's is refused
    identity = _canonical_identity(fmt=fmt, quick=quick, seed=seed, link_length_m=link_length_m,
                                   beyond=beyond, overrides=overrides, plant=plant,
                                   config_file=config_file)
    with staged_folder(out, command="reproduce", identity=identity, seed=seed) as claim:
        index = _write_reproduction(claim.path, fmt=fmt, quick=quick, seed=seed,
                                    link_length_m=link_length_m, beyond=beyond,
                                    progress=progress, overrides=overrides, plant=plant,
                                    config_file=config_file)
    index["out"] = str(out)
    return index


def _canonical_identity(**options) -> dict:
    from flexjoint._version import __version__

    return json.loads(json.dumps({**options, "version": __version__}, sort_keys=True,
                                 default=json_default))


def _write_reproduction(out: Path, *, fmt, quick, seed, link_length_m, beyond, progress,
                        overrides, plant, config_file) -> dict:
    from flexjoint.experiments.reproduction import ReproductionConfig, run_reproduction
    from flexjoint.presentation import report
    from flexjoint.presentation.plotting import paper as plotting

    t_start = time.perf_counter()
    note = progress or (lambda stage, frac: None)
    from flexjoint.models.params import JointParams

    opts = {"seed": seed, **(overrides or {})}
    cfg = ReproductionConfig(quick=quick, link_length_m=link_length_m, **opts)
    params = JointParams.paper().replace(**plant) if plant else JointParams.paper()
    data = run_reproduction(cfg, params=params, progress=lambda s, f: note(s, 0.75 * f))
    stages = {"compute_s": time.perf_counter() - t_start}
    t_fig = time.perf_counter()
    files: dict[str, list[str]] = {}
    images: dict[str, bytes] = {}
    written: list[str] = []
    keys = list(data.figures)
    for i, key in enumerate(keys):
        fd = data.figures[key]
        note(f"figure {key}", 0.75 + 0.2 * i / len(keys))
        fig = plotting.make_figure(fd)
        png = plotting.figure_bytes(fig, "png")
        images[key] = png
        blob = png if fmt == "png" else plotting.figure_bytes(fig, fmt)
        names = [f"{key}.{fmt}"]
        atomic_write_bytes(out / names[0], blob)
        for table, cols in fd.tables.items():
            name = f"{key}.csv" if table == "" else f"{key}_{table}.csv"
            atomic_write_bytes(out / name, _csv_bytes(cols))
            names.append(name)
        files[key] = names
        written.extend(names)
    stages["figures_and_csv_s"] = time.perf_counter() - t_fig
    claims_csv = io.StringIO()
    w = csv.writer(claims_csv, lineterminator="\n")
    w.writerow(["id", "where", "claim", "paper", "flexjoint", "verdict", "detail"])
    for c in data.claims:
        w.writerow([c.id, c.where, c.claim, c.paper, c.flexjoint, c.verdict, c.detail])
    atomic_write_text(out / "claims.csv", claims_csv.getvalue())
    written.append("claims.csv")
    beyond_data = None
    if beyond:
        note("beyond the paper", 0.96)
        t_b = time.perf_counter()
        beyond_data = _beyond(quick, cfg.seed)
        stages["beyond_s"] = time.perf_counter() - t_b
    vers = report.versions()
    run_time = time.perf_counter() - t_start
    summary = data.to_dict()
    # wall-clock times live in timings.json, so that summary.json (like every CSV and
    # figure) is bit-identical for the same inputs and seed
    timings = {"run_time_s": run_time, "stage_times_s": stages,
               "computation_times_s": summary.pop("timings_s", {})}
    atomic_write_json(out / "timings.json", timings)
    written.append("timings.json")
    summary["versions"] = vers
    summary["files"] = files
    summary["config_file"] = config_file
    if beyond_data is not None:
        summary["beyond"] = beyond_data
    summary = json.loads(json.dumps(summary, default=json_default))
    _check_finite(summary)
    atomic_write_json(out / "summary.json", summary)
    written.append("summary.json")
    page = report.render_report(data, images, files=files, run_time_s=run_time,
                                versions_info=vers, beyond=beyond_data,
                                stage_times_s=stages)
    atomic_write_text(out / "report.html", page)
    written.append("report.html")
    verdicts: dict[str, int] = {}
    for c in data.claims:
        verdicts[c.verdict] = verdicts.get(c.verdict, 0) + 1
    index = {"out": str(out), "files": written, "verdicts": verdicts,
             "run_time_s": time.perf_counter() - t_start}
    if beyond_data is not None and "error" in beyond_data:
        index["beyond_error"] = beyond_data["error"]
    return index


def _reproduce(args) -> int:
    overrides, plant, _ = _read_config(args)
    prog = _Progress(not args.quiet)
    try:
        index = write_reproduction(args.out, fmt=args.fmt, quick=args.quick, seed=args.seed,
                                   link_length_m=args.link_length, beyond=not args.no_beyond,
                                   progress=prog, overrides=overrides, plant=plant,
                                   config_file=args.config)
    finally:
        prog.done()
    if args.json:
        emit_json(index)
    elif not args.quiet:
        v = index["verdicts"]
        print(f"flexjoint reproduce: {len(index['files'])} files in {index['out']} "
              f"({index['run_time_s']:.1f} s); claims: "
              + ", ".join(f"{n} {k}" for k, n in sorted(v.items())))
        print(f"report: {Path(index['out']) / 'report.html'}")
    if "beyond_error" in index and not args.quiet:
        print(f"flexjoint reproduce: note: 'beyond the paper' section skipped: "
              f"{index['beyond_error']}", file=sys.stderr)
    return EXIT_OK
