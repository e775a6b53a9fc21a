"""``flexjoint sweep``: a grid or random design over any option of ``track`` or ``arm track``.

Example::

    flexjoint sweep --grid Ts=0.5:2:16 --grid K=80:160:9 \\
        --random Jl=uniform:6:10 --samples 4 --out runs/sweep
    flexjoint sweep --command arm-track --set goal.1=60 --set goal.2=-30 \\
        --grid stiffness-scale=0.8:1.2:5 --grid controller=fixed-time,pd-gravity

Keys are spelled like the options without ``--`` (:mod:`flexjoint.vocabulary`:
``K``, ``Jl``, ``tf``, ``controller``, ``Ts``, ``dt``, ``x0``, ...; per joint ``start.1``,
``goal.2``; ``flexjoint sweep --list-options`` prints them with their defaults).
``--grid KEY=LO:HI:N`` (N evenly spaced values) or ``KEY=a,b,c``;
``--random KEY=uniform:LO:HI`` (also
``normal:MEAN:SD[:K]``, ``loguniform:LO:HI``) drawn ``--samples`` times per grid point;
``--set KEY=VALUE`` fixes a value; ``--config FILE`` reads a ``track`` config file.
Degenerate axes are refused (exit 2) with the ``--set`` that says the same: a grid whose
values repeat (``K=80:80:3``, three identical runs) and a random axis that always
draws one value (``uniform:6:6``, ``normal:8:0``, ``loguniform:7:7``).

With ``--out DIR`` (an owned folder, resumable with ``--resume``): ``runs.parquet`` (one row
per run: swept values and ``track``'s metrics; ``pandas.read_parquet``), ``summary.json``,
``sweep_<metric>.png``, ``manifest.json`` and ``chunks/``. Runs share the Monte Carlo's
runner: seeded by ``(seed, chunk)``, ``--executor dask`` gives the same numbers.
"""

from __future__ import annotations

import sys
from pathlib import Path

from flexjoint.cli._common import EXIT_OK, emit_json
from flexjoint.cli.montecarlo import add_executor_options, add_resource_options, resource_limits
from flexjoint.errors import InvalidParameterError, InvalidTypeError, UnknownOptionError
from flexjoint.vocabulary import library_value

__all__ = ["register"]

#: ``arm track`` config keys -> arm-track sweep options (per-joint lists expand to .1, .2, ...)
_ARM_CONFIG_KEYS = {"robot": "arm.robot", "tf": "move.tf", "plan": "move.plan",
                    "feedforward": "controller.feedforward", "controller": "controller.kind",
                    "duration": "simulation.duration", "x0": "simulation.initial_condition",
                    "start_deg": "move.start_deg", "goal_deg": "move.goal_deg",
                    "damping": "arm.damping"}


#: sweep keys (spelled like the options, :mod:`flexjoint.vocabulary`) -> the study's keys
TRACK_SWEEP_KEYS = {
    "K": "plant.K", "Jm": "plant.J_m", "Jl": "plant.J_l", "Mgl": "plant.Mgl",
    "eps6": "trajectory.eps6", "tf": "trajectory.tf", "start": "trajectory.eta0_deg",
    "goal": "trajectory.etaf_deg", "controller": "controller.kind",
    **{k: f"controller.{k.replace('-', '_')}" for k in (
        "alpha", "xi", "Te", "Ts", "alpha-s", "fe1", "q1", "q2", "alpha1", "alpha2", "kappa1",
        "kappa2", "omega-sgn")},
    "sample-time": "controller.sample_time",
    "dt": "simulation.dt", "duration": "simulation.duration", "tol": "simulation.tol",
    "method": "simulation.method", "x0": "simulation.initial_condition",
    "gravity-compensation": "simulation.gravity_compensation",
}
ARM_SWEEP_KEYS = {
    "robot": "arm.robot", "stiffness-scale": "arm.stiffness_scale",
    "payload-scale": "arm.payload_scale", "damping": "arm.damping",
    "nominal-model": "model.nominal",
    **{f"{w}.{j}": f"move.{w}_deg.{j}" for w in ("start", "goal") for j in range(1, 8)},
    "tf": "move.tf", "plan": "move.plan", "controller": "controller.kind",
    "feedforward": "controller.feedforward", "duration": "simulation.duration",
    "x0": "simulation.initial_condition", "tol": "simulation.tol",
    "sample-time": "controller.sample_time",
}


def _sweep_keys(command: str) -> dict[str, str]:
    return ARM_SWEEP_KEYS if command == "arm-track" else TRACK_SWEEP_KEYS


def _study_spec(text: str, command: str, option: str) -> str:
    """``Jl=6:10:3`` -> ``plant.J_l=6:10:3`` (values of --x0 to the library's spelling)."""
    from flexjoint.vocabulary import library_value, suggest

    key, sep, value = text.partition("=")
    keys = _sweep_keys(command)
    name = key.strip()
    if not sep:
        raise InvalidParameterError(
            f"{option} must look like KEY=VALUES (e.g. Ts=0.5:2:16), got {text!r}")
    if name not in keys:
        raise InvalidParameterError(
            f"{option} {text!r}: unknown key {name!r} of a {command} sweep"
            f"{suggest(name, keys)} (flexjoint sweep --list-options lists them)")
    if name == "x0":
        value = ",".join(library_value("x0", v.strip()) for v in value.split(","))
    return f"{keys[name]}{sep}{value}"


def _cli_words(text: str, command: str) -> str:
    """A study message in the command line's keys (``plant.K`` -> ``K``)."""
    import re

    table = _sweep_keys(command)
    for cli, study in sorted(table.items(), key=lambda kv: -len(kv[1])):
        text = re.sub(rf"(?<![\w.]){re.escape(study)}(?![\w])", cli, text)
    for lib, cli in (("rest_at_zero", "rest-at-zero"), ("on_reference", "on-reference")):
        text = text.replace(lib, cli)
    return text


def _short(value) -> str:
    """A swept value as a reader wants it: ``133.333`` for ``133.33333333333334``."""
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def _cli_key(study_key: str, command: str) -> str:
    inverse = {v: k for k, v in _sweep_keys(command).items()}
    return inverse.get(study_key, study_key)


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep",
        help="grid/random sweep over the options of 'track' or 'arm track'; one row per run "
             "to Parquet",
        description=(
            "Run 'track' (or, with --command arm-track, 'arm track') over a grid and/or "
            "random design of its options (keys spelled like the options, without '--'), "
            "e.g. --grid Ts=0.5:2:16 --grid K=80:160:9 --random Jl=uniform:6:10 --samples 4; "
            "--list-options lists the keys. Writes runs.parquet, summary.json and figures to "
            "--out DIR; seeded, resumable, local or Dask."),
    )
    p.add_argument("--command", dest="sweep_command", default="track",
                   choices=("track", "arm-track"),
                   help="what every run is: 'track' (the single joint, default) or "
                        "'arm-track' (an elastic-joint arm, 'flexjoint arm track'); "
                        "--list-options shows each one's options")
    p.add_argument("--grid", action="append", default=[], metavar="KEY=LO:HI:N",
                   help="grid axis: N values from LO to HI, or KEY=a,b,c (repeatable)")
    p.add_argument("--random", action="append", default=[], metavar="KEY=DIST",
                   help="random axis: uniform:LO:HI, normal:MEAN:SD[:K] or loguniform:LO:HI "
                        "(repeatable)")
    p.add_argument("--samples", type=int, default=None, metavar="N",
                   help="random draws per grid point (default 100 with --random, else 1)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="fix an option for every run (repeatable)")
    p.add_argument("--config", default=None, metavar="FILE",
                   help="a 'track' (or, with --command arm-track, an 'arm track') TOML config "
                        "file: the base values of the sweep")
    p.add_argument("--seed", type=int, default=0, metavar="N",
                   help="root seed of the random axes (default 0)")
    p.add_argument("--chunk-size", type=int, default=100, metavar="N",
                   help="runs per chunk (one task; default 100)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="write runs.parquet, summary.json and figures to DIR (owned folder)")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted sweep in --out DIR (same result)")
    p.add_argument("--list-options", action="store_true",
                   help="print the options a sweep can set, with their defaults, and exit")
    add_executor_options(p)
    add_resource_options(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print machine-readable JSON")
    p.set_defaults(handler=_sweep)


def _arm_config_base(path) -> dict:
    """Base values from an ``arm track`` config file (only the keys it sets)."""
    from flexjoint._io import read_toml

    cfg = read_toml(path, "--config")
    from flexjoint.errors import reject_unknown

    reject_unknown(cfg, _ARM_CONFIG_KEYS, context=f"--config {path} (arm-track sweep)")
    base: dict = {}
    for key, value in cfg.items():
        opt = _ARM_CONFIG_KEYS[key]
        if key in ("start_deg", "goal_deg"):
            values = value if isinstance(value, list) else [value]
            for j, v in enumerate(values, start=1):
                base[f"{opt}.{j}"] = v
        elif key == "damping" and isinstance(value, list):
            if len(set(value)) != 1:
                raise InvalidParameterError(
                    f"--config {path}: damping must be one value for every joint in a sweep "
                    f"(arm.damping), got {value!r}")
            base[opt] = value[0]
        else:
            base[opt] = library_value("x0", value) if key == "x0" else value
    return base


def _config_base(path) -> dict:
    """Base values from a ``track`` config file (only the keys it sets)."""
    from flexjoint.cli._common import load_config_quiet
    from flexjoint.config import default_value

    cfg = load_config_quiet(path, "track")
    base = {}
    for section, values in cfg.items():
        for key, value in values.items():
            study = {"trajectory.start_deg": "trajectory.eta0_deg",
                     "trajectory.goal_deg": "trajectory.etaf_deg",
                     "simulation.x0": "simulation.initial_condition"}.get(
                f"{section}.{key}", f"{section}.{key}")
            if key == "x0":
                value = library_value("x0", value)
            if section == "simulation" and key == "method":
                # the command line's --method for the config's sample time (vocabulary):
                # rk4 samples the controller when sample_time > 0 (the study's rk4-zoh),
                # rk4-compiled is then what "auto" runs
                ts = cfg.get("controller", {}).get("sample_time", default_value(
                    "track", "controller", "sample_time"))
                if ts > 0:
                    value = {"rk4": "rk4-zoh", "rk4-compiled": "auto"}.get(value, value)
            base[study] = value
    return base


def _estimate(design, chunk_size, info):
    from flexjoint.studies.budget import estimate_study

    # the worst case over grid and random axes (a random dt/duration is bounded by its
    # support: uniform/loguniform LO..HI, normal MEAN ± K·SD)
    def worst(key, default, pick):
        if key in design.swept:
            return pick(design.value_range(key))
        return design.base.get(key, default)

    dt = float(worst("simulation.dt", 1e-4, min))
    dur = float(worst("simulation.duration", 5.0, max))
    save_every = max(1, int(round(1e-3 / dt)))
    n_saved = int(min(dur / dt / save_every, 1e18)) + 2     # finite for dur 1e308, dt 1e-9
    est = estimate_study(n_samples=design.n_runs, runs_per_sample=1, t_span_s=dur, dt_s=dt,
                         chunk_size=chunk_size, n_saved=3 * n_saved,
                         kept_columns=len(design.swept) + 10,
                         input_columns=len(design.swept) + 10, workers=info.workers,
                         in_process=info.kind == "local")
    if design.command == "arm-track":
        # measured per run on this machine (2026-12-15): planar2 ~16 ms (fixed-time, 3 s),
        # ur5 ~2.5 s, i.e. ~10x and ~1500x the single-joint step model of the estimate
        from dataclasses import replace

        robots = {v for k, vs in design.grid if k == "arm.robot" for v in vs} or {
            design.base.get("arm.robot", "planar2")}
        return replace(est, time_s=(10.0 if robots == {"planar2"} else 1500.0) * est.time_s)
    method = design.base.get("simulation.method", "auto")
    if method in ("rk4", "rk4-zoh", "scipy") or any(
            k == "simulation.method" and set(v) & {"rk4", "rk4-zoh", "scipy"}
            for k, v in design.grid):
        from dataclasses import replace

        est = replace(est, time_s=30.0 * est.time_s)
    return est


def _sweep(args) -> int:
    from flexjoint._io import atomic_write_json, claim_folder
    from flexjoint.studies.budget import check_budget
    from flexjoint.studies.executors import open_executor
    from flexjoint.studies.runner import run_chunked, run_identity, tqdm_progress
    from flexjoint.studies.store import ChunkStore
    from flexjoint.studies.sweep import (
        SweepTask,
        column_name,
        decode_column,
        design_from_strings,
        sweep_command,
        sweep_summary,
    )

    command = sweep_command(args.sweep_command)
    if args.list_options:
        from flexjoint.vocabulary import cli_value

        rows = {_cli_key(k, args.sweep_command): {
            "default": cli_value("x0", o.default), "unit": o.unit, **(
                {"choices": [cli_value("x0", c) for c in o.choices]} if o.choices else {})}
            for k, o in command.options.items()}
        rows["x0"]["default"] = "rest-at-zero"   # the one default (set at the edge for arms)
        if args.json:
            emit_json(rows)
        else:
            for k, r in rows.items():
                extra = f" (one of {', '.join(r['choices'])})" if "choices" in r else ""
                unit = f" {r['unit']}" if r["unit"] else ""
                print(f"{k:34s} default {r['default']!r}{unit}{extra}")
        return EXIT_OK
    if args.seed < 0:
        raise InvalidParameterError(f"--seed must be >= 0, got {args.seed}")
    if args.chunk_size < 1:
        raise InvalidParameterError(f"--chunk-size must be >= 1, got {args.chunk_size}")
    if args.resume and args.out is None:
        raise InvalidParameterError("--resume needs --out DIR (the folder of the sweep)")
    max_memory, max_steps = resource_limits(args)
    if args.out is not None:
        try:   # before any work: the table needs pyarrow
            import pyarrow  # noqa: F401
        except ImportError:  # pragma: no cover - exercised without the extra
            from flexjoint.errors import FlexjointError

            raise FlexjointError('writing runs.parquet needs pyarrow: pip install '
                                 '"flexjoint[studies]"') from None
    if args.config is None:
        base = {}
    else:
        base = (_arm_config_base(args.config) if args.sweep_command == "arm-track"
                else _config_base(args.config))
    cmd = args.sweep_command
    if cmd == "arm-track":   # the one --x0 default of every command (vocabulary)
        base.setdefault("simulation.initial_condition", library_value("x0", "rest-at-zero"))
    # the user's own words are checked first (their errors quote what was typed)
    specs = ([_study_spec(t, cmd, "--grid") for t in args.grid],
             [_study_spec(t, cmd, "--random") for t in args.random],
             [_study_spec(t, cmd, "--set") for t in args.set])
    try:
        design = design_from_strings(*specs, args.samples, base=base, command=cmd)
    except (InvalidParameterError, InvalidTypeError, UnknownOptionError) as exc:
        # the study's message in the options' keys
        raise type(exc)(_cli_words(str(exc), cmd)) from None
    quiet = args.quiet or args.json
    meta = {"design": design.to_dict()}
    from flexjoint.studies.executors import planned_executor

    budget = {"max_memory": max_memory, "max_steps": max_steps, "memory_options": "--chunk-size",
              "steps_options": "the grid sizes, --samples or simulation.dt"}
    check_budget(_estimate(design, args.chunk_size, planned_executor(    # before any process
        args.executor, workers=args.workers, scheduler=args.scheduler,
        max_memory=max_memory)), **budget)
    with open_executor(args.executor, workers=args.workers, scheduler=args.scheduler,
                       connect_timeout=args.connect_timeout, max_memory=max_memory) as info:
        est = _estimate(design, args.chunk_size, info)
        check_budget(est, **budget)
        store = None
        if args.out is not None:
            claim = claim_folder(args.out, command="sweep", seed=args.seed, resume=args.resume,
                                 identity=run_identity(design.n_runs, args.chunk_size,
                                                       args.seed, meta))
            store = ChunkStore(claim, "chunks", own_claim=True)
        if not quiet:  # after every refusal (an exit-2 error is one line)
            import dataclasses

            from flexjoint.cli._compile_notice import compile_notice

            path = "arm track" if args.sweep_command == "arm-track" else "sweep"
            est = dataclasses.replace(est, time_s=est.time_s + compile_notice("sweep", path))
            print(f"flexjoint sweep: estimate: {est.describe()}", file=sys.stderr)
        try:
            run = run_chunked(SweepTask(design), design.n_runs, chunk_size=args.chunk_size,
                              seed=args.seed, store=store, executor=info.executor,
                              progress=tqdm_progress(design.n_runs, desc="sweep",
                                                     unit="run", enabled=not quiet),
                              meta=meta)
            table = run.data
            summary = {"design": design.to_dict(), "seed": args.seed,
                       "run": run.to_dict(bookkeeping=False),
                       **sweep_summary(design, table)}
            if store is not None:
                _write_outputs(args.out, design, table, summary, column_name, decode_column)
                atomic_write_json(args.out / "summary.json", summary)
        finally:
            if store is not None:
                store.close()
    if args.json:
        emit_json(summary)
        return EXIT_OK
    print(f"Sweep: {design.n_runs} runs ({design.n_grid} grid points × {design.samples}), "
          f"swept {', '.join(design.swept)}; diverged: {summary['diverged']}"
          + "".join(f"; {k}: {summary[k]}" for k in ("failed", "fallback")
                    if summary.get(k) and (k != "failed" or summary[k] != summary["diverged"])))
    if summary.get("fallback"):
        print("  integrator fallback (solver='auto', adaptive step collapsed): see the rows' "
              "fallback column")
    for k, row in summary["metrics"].items():
        if row["n_valid"]:
            print(f"  {k:34s} min {row['min']:.4g}  median {row['p50']:.4g}  max "
                  f"{row['max']:.4g}  (valid {row['n_valid']})")
    if "best_residual_run" in summary:
        b = summary["best_residual_run"]
        print(f"  smallest {command.best_metric} {b[command.best_metric]:.4g} (run {b['run']}): "
              + ", ".join(f"{_cli_key(k, command.name)}={_short(b[k])}" for k in design.swept))
    if args.out is not None:
        print(f"wrote {args.out / 'runs.parquet'}, summary.json and figures")
    return EXIT_OK


def _write_outputs(out, design, table, summary, column_name, decode_column) -> None:
    import numpy as np

    from flexjoint.presentation.plotting.beyond import save_figure
    from flexjoint.presentation.plotting.studies import sweep_figure
    from flexjoint.studies.store import write_parquet
    from flexjoint.studies.sweep import sweep_command

    command = sweep_command(design.command)
    cols = {"run": table["run"]}
    for k in design.swept:
        cols[k] = decode_column(k, table[column_name(k)], design.command)
    for k in command.metrics:
        cols[k] = table[k]
    write_parquet(out / "runs.parquet", cols,
                  metadata={"flexjoint.study_hash": summary["run"]["config_hash"],
                            "flexjoint.seed": summary["seed"]})
    units = {k: o.unit for k, o in command.options.items()}
    n_div = int(np.sum(table["diverged"]))
    for metric in command.figure_metrics:
        fig = sweep_figure(cols, metric, grid=design.grid, random=[k for k, _ in design.random],
                           samples=design.samples, columns={k: k for k in design.swept},
                           units=units, title=f"sweep: {design.n_runs} runs" + (
                               f", {n_div} diverged (not drawn)" if n_div else ""))
        save_figure(fig, out / f"sweep_{metric}.png")
