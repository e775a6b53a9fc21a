"""``flexjoint montecarlo``: closed loop under parameter spread and disturbances.

Both controllers (or one) on plants with K, J_m, J_l, Mgl perturbed and random
step/sinusoid/band-limited disturbances; seeded, streamed chunk by chunk through the
compiled batch kernels (memory bounded by ``--chunk-size``), resumable (``--out DIR
--resume``), on this machine or a Dask cluster (``--executor dask --workers N`` or
``--scheduler ADDRESS``; same numbers). Before it starts, the study's steps, memory and
time are estimated; beyond ``--max-memory`` / ``--max-steps`` it is refused (exit 2).

``--out DIR`` is an owned folder (:func:`flexjoint._io.claim_folder`): ``manifest.json``
(command, study hash, seed, version), ``chunks/chunk-*.npz`` (marked with the study hash),
``summary.json`` (identical after a resume), ``resolved_config.toml``, ``histograms.png``.
Another run into it is refused with exit 2, naming the owner.
"""

from __future__ import annotations

import math
import sys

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
from flexjoint.vocabulary import library_value

__all__ = ["register", "add_resource_options", "add_executor_options"]


def add_executor_options(p) -> None:
    """``--executor``, ``--workers``, ``--scheduler`` (shared with ``sweep``)."""
    p.add_argument("--executor", default="local", choices=("local", "dask"),
                   help="where chunks run: local (this process, every core; default) or dask")
    from flexjoint.cli._common import _int_text

    p.add_argument("--workers", type=_int_text, default=None, metavar="N",
                   help="with --executor dask: start a local cluster of N worker processes "
                        "(default: one per core)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="with --executor dask: use the running scheduler at ADDRESS "
                        "(e.g. tcp://host:8786) instead of a local cluster")
    from flexjoint.cli._common import positive_float

    p.add_argument("--connect-timeout", type=positive_float, default=None, metavar="S",
                   help="with --scheduler: seconds to reach it before giving up (default 5)")


def add_resource_options(p) -> None:
    """``--max-memory``, ``--max-steps`` (shared with ``sweep``)."""
    from flexjoint.cli._common import memory_size
    from flexjoint.studies.budget import DEFAULT_MAX_STEPS

    p.add_argument("--max-memory", type=memory_size, default=None, metavar="SIZE",
                   help="refuse to start if the estimated peak memory exceeds SIZE (512MB, "
                        "4GB; a bare number is MB; default: half of this machine's RAM)")
    p.add_argument("--max-steps", type=float, default=None, metavar="N",
                   help=f"refuse to start beyond N integration steps in total (default "
                        f"{DEFAULT_MAX_STEPS:.0e}, about an hour on 2 cores)")


def resource_limits(args) -> tuple[int | None, int | None]:
    mem = args.max_memory          # bytes (cli._common.memory_size)
    steps = None
    if args.max_steps is not None:
        if not (math.isfinite(args.max_steps) and args.max_steps >= 1):
            raise InvalidParameterError(f"--max-steps must be >= 1, got {args.max_steps!r}")
        steps = int(args.max_steps)
    return mem, steps


def register(subparsers) -> None:
    m = subparsers.add_parser(
        "montecarlo",
        help="Monte Carlo of the closed loop under parameter spread and disturbances",
        description=(
            "Closed loop (fixed-time and/or finite-time NTSMC, nominal model in the "
            "controller) tracking the paper's plan (eq. 58) on plants with K, J_m, J_l, Mgl "
            "perturbed and random step/sinusoid/band-limited disturbances. Seeded; with "
            "--out DIR the finished chunks are kept and --resume continues a run; "
            "--executor dask spreads the chunks over a Dask cluster (same numbers)."),
    )
    add_options(m, "montecarlo", MONTECARLO_OPTIONS, helps={
        "montecarlo.plan": "motor plan tracked: 'paper' (eq. 58: HOTP ε6 = 4.2146e-3, "
                              "t_f = 2.928 s) or a planner of 'flexjoint compare' (e.g. "
                              "flatness, robust-9)",
        "montecarlo.plan_tf": "plan duration for --plan other than 'paper' (absent: 3 s)"})
    m.add_argument("--out", type=out_path, default=None, metavar="DIR",
                   help="keep chunks, summary.json and histograms in DIR (an owned folder)")
    m.add_argument("--resume", action="store_true",
                   help="continue an interrupted run in --out DIR (same result)")
    add_executor_options(m)
    add_resource_options(m)
    m.add_argument("--quiet", action="store_true", help="no progress bar")
    m.add_argument("--json", action="store_true", help="print machine-readable JSON")
    add_config_option(m)
    m.set_defaults(handler=_montecarlo)


_PLANT = ("plant.K", "plant.J_m", "plant.J_l", "plant.Mgl")
MONTECARLO_OPTIONS = (
    *_PLANT, "montecarlo.samples", "montecarlo.seed", "montecarlo.controller",
    "montecarlo.spread", "montecarlo.distribution", "montecarlo.step_amplitude",
    "montecarlo.sin_amplitude", "montecarlo.noise_rms", "simulation.dt", "simulation.x0",
    "simulation.tol", "montecarlo.plan", "montecarlo.plan_tf", "trajectory.start_deg",
    "trajectory.goal_deg", "montecarlo.motor_command", "montecarlo.chunk_size",
)


def _plan_text(args, reference) -> str:
    """The plan of the header in the command line's units: ``paper (HOTP eq. 58, t_f = 2.928
    s), 5° -> 45°``."""
    what = "HOTP eq. 58, " if args.plan == "paper" else ""
    tf = getattr(reference, "t_f", None)
    span = f"{what}t_f = {tf:g} s" if tf is not None else what.rstrip(", ")
    return f"{args.plan} ({span}), {args.start:g}° -> {args.goal:g}°"


def _mc_reference(args, params):
    from flexjoint.trajectories.polynomial import HOTP

    if args.start == args.goal:
        raise InvalidParameterError(
            f"--start and --goal must differ (got {args.start!r} deg for both)")
    eta0, etaf = deg(args.start), deg(args.goal)
    if args.plan == "paper":
        if args.tf is not None:
            raise InvalidParameterError(
                "--tf applies to --plan other than 'paper' (eq. 58 fixes t_f = 2.928 s)")
        return HOTP(4.2146e-3, 2.928, eta0, etaf)
    # the planners (and their optimisers) only for a plan other than the paper's
    from flexjoint.experiments.beyond import PLANNER_NAMES, make_planner

    if args.plan not in PLANNER_NAMES:
        raise InvalidParameterError(
            f"--plan must be 'paper' or one of {', '.join(PLANNER_NAMES)}, "
            f"got {args.plan!r}")
    tf = 3.0 if args.tf is None else args.tf
    if not tf > 0:
        raise InvalidParameterError(f"--tf must be > 0 s, got {tf!r} s")
    return make_planner(args.plan, tf, params, eta0, etaf, rng=args.seed)


def montecarlo_estimate(cfg, ctrls, reference, info):
    """The budget estimate of a Monte Carlo study (see :mod:`flexjoint.studies.budget`)."""
    from dataclasses import replace

    from flexjoint.studies.budget import STUDY_STEP_S, estimate_study
    from flexjoint.studies.montecarlo import compiled_supported

    n_c = len(ctrls)
    compiled = all(compiled_supported(c, reference, cfg) for c in ctrls.values())
    est = estimate_study(
        n_samples=cfg.n_samples, runs_per_sample=n_c, t_span_s=cfg.t_end, dt_s=cfg.dt,
        chunk_size=cfg.chunk_size, n_sines=1 + cfg.noise_components, kept_columns=5 * n_c,
        input_columns=8 + cfg.noise_components + 5 * n_c, workers=info.workers,
        in_process=info.kind == "local", n_saved=0 if compiled else None,
        step_cost_s=STUDY_STEP_S if compiled else None)
    if not compiled:
        # numpy RK4 path: ~30x slower per step, ~3 full-length arrays per run and state
        est = replace(est, time_s=est.time_s * 30.0, memory_bytes=4 * est.memory_bytes)
    return est


def _montecarlo(args) -> int:
    from flexjoint._io import atomic_write_json, claim_folder
    from flexjoint.studies.budget import check_budget
    from flexjoint.studies.executors import open_executor
    from flexjoint.studies.montecarlo import (
        MonteCarloConfig,
        default_controllers,
        montecarlo_meta,
        run_montecarlo,
    )
    from flexjoint.studies.runner import run_identity, tqdm_progress
    from flexjoint.studies.store import ChunkStore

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
    max_memory, max_steps = resource_limits(args)
    from flexjoint.models.params import JointParams

    params = JointParams(**resolved["plant"])
    cfg = MonteCarloConfig(
        n_samples=args.samples, spread=args.spread, distribution=args.distribution,
        perturb=tuple(mc.get("perturb", ("K", "J_m", "J_l", "Mgl"))),
        step_amplitude=args.step_amplitude, sin_amplitude=args.sin_amplitude,
        sin_band=tuple(mc.get("sin_band", (0.2, 2.0))), noise_rms=args.noise_rms,
        noise_band=tuple(mc.get("noise_band", (1.0, 20.0))),
        noise_components=int(mc.get("noise_components", 16)), dt=args.dt,
        tol=args.tol, chunk_size=args.chunk_size, x0=library_value("x0", args.x0),
        command=args.motor_command,
    )
    reference = _mc_reference(args, params)
    ctrls = default_controllers()
    if args.controller != "both":
        ctrls = {args.controller: ctrls[args.controller]}
    quiet = args.quiet or args.json
    from flexjoint.studies.executors import planned_executor

    budget = {"max_memory": max_memory, "max_steps": max_steps,
              "memory_options": "--chunk-size or --samples", "steps_options": "--samples or --dt"}
    check_budget(montecarlo_estimate(cfg, ctrls, reference, planned_executor(  # before any
        args.executor, workers=args.workers, scheduler=args.scheduler,
        max_memory=max_memory)), **budget)  # process
    with open_executor(args.executor, workers=args.workers, scheduler=args.scheduler,
                       connect_timeout=args.connect_timeout, max_memory=max_memory) as info:
        est = montecarlo_estimate(cfg, ctrls, reference, info)
        check_budget(est, **budget)
        store = None
        if args.out is not None:
            meta = montecarlo_meta(cfg, params, reference, ctrls)
            claim = claim_folder(args.out, command="montecarlo", seed=args.seed,
                                 resume=args.resume,
                                 identity=run_identity(cfg.n_samples, cfg.chunk_size,
                                                       args.seed, meta))
            store = ChunkStore(claim, "chunks", own_claim=True)
        if not quiet:  # after every refusal (an exit-2 error is one line)
            import dataclasses

            from flexjoint.cli._compile_notice import compile_notice

            est = dataclasses.replace(est, time_s=est.time_s + compile_notice("montecarlo"))
            print(f"flexjoint montecarlo: estimate: {est.describe()}", file=sys.stderr)
        try:
            prog = tqdm_progress(cfg.n_samples, desc="montecarlo", enabled=not quiet)
            res = run_montecarlo(cfg, params=params, reference=reference, controllers=ctrls,
                                 seed=args.seed, store=store, progress=prog,
                                 executor=info.executor, keep_inputs=False,
                                 n_threads=info.n_threads)
            out = res.to_dict()
            if store is not None:
                from flexjoint.config import save_resolved
                from flexjoint.presentation.plotting.beyond import montecarlo_figure, save_figure

                atomic_write_json(args.out / "summary.json", out)
                save_resolved(args.out, resolved)
                save_figure(montecarlo_figure(
                    out["histograms"], title=f"Monte Carlo, {cfg.n_samples} samples, seed "
                                             f"{res.seed}, ±{100 * cfg.spread:g} % "
                                             f"{cfg.distribution}"),
                    args.out / "histograms.png")
        finally:
            if store is not None:
                store.close()
    if args.json:
        emit_json(out)
        return EXIT_OK
    print(f"Monte Carlo: {cfg.n_samples} samples, seed {res.seed}, "
          f"{', '.join(cfg.perturb)} ±{100 * cfg.spread:g} % ({cfg.distribution}), "
          f"disturbance step ≤ {cfg.step_amplitude:g} N·m, sine {cfg.sin_amplitude:g} N·m, "
          f"noise {cfg.noise_rms:g} N·m rms; dt {cfg.dt:g} s, x0 {args.x0}, "
          f"motor command {cfg.command}; plan {_plan_text(args, reference)}")
    how = []
    for ctrl, it in res.integrators.items():
        extra = (f"{it['error_norm'] + ' norm, ' if 'error_norm' in it else ''}"
                 f"rtol {it['rtol']:g}, metrics every {it['metric_grid_s']:g} s"
                 if "rtol" in it else f"dt {it.get('dt_s', cfg.dt):g} s")
        how.append(f"{ctrl} {it['solver']} ({extra})")
    ts = sorted({it["sample_time_s"] for it in res.integrators.values()})
    print("integrators: " + "; ".join(how) + "; controller sample time "
          + ", ".join("0 s (continuous)" if t == 0 else f"{t:g} s" for t in ts))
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
        print(f"\nwrote {args.out / 'summary.json'} and {args.out / 'histograms.png'}"
              + (f" (resumed: {len(res.chunks['reused'])} chunks reused)"
                 if res.chunks.get("reused") else ""))
    return EXIT_OK
