"""``flexjoint reproduce``: every simulation figure of the paper, its data and a report.

Writes into ``--out`` (default ``./flexjoint-reproduction``): one figure per paper figure
(Figs. 3-12) and the fixed-time property figure in ``--format`` (png, svg or pdf), the
CSV data behind each, ``claims.csv`` (the claims table), ``summary.json`` (every number
the report quotes) and a self-contained ``report.html`` (figures embedded, opens
offline). Progress goes to stderr on a terminal unless ``--quiet``.
"""

from __future__ import annotations

import csv
import functools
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
    add_options,
    apply_config,
    emit_json,
    ensure_out_dir,
)
from flexjoint.errors import InvalidParameterError, check_positive

__all__ = ["register", "write_reproduction"]

_FORMATS = ("png", "svg", "pdf")


#: the config keys ``reproduce`` exposes as options (flags from flexjoint.config.SCHEMA)
REPRODUCE_OPTIONS = (
    "plant.K", "plant.J_m", "plant.J_l", "plant.Mgl",
    "controller.alpha", "controller.xi", "controller.Te", "controller.alpha_s",
    "controller.q1", "controller.q2", "controller.alpha1", "controller.alpha2",
    "controller.kappa1", "controller.kappa2", "controller.omega_sgn",
    "simulation.dt", "simulation.duration", "simulation.method",
    "pso.particles", "pso.iterations", "pso.seed",
    "output.format", "reproduce.quick", "reproduce.beyond",
    ("reproduce.link_length_m", "link_length"),
)
#: reproduce's integrators: --method -> (ReproductionConfig.method, compiled kernels)
_METHODS = {"auto": ("rk4-zoh", True),     # the default: the 2 kHz controller, compiled
            "rk4-zoh-compiled": ("rk4-zoh", True), "rk4-compiled": ("rk4", True),
            "rk4-zoh": ("rk4-zoh", False), "rk4": ("rk4", False)}
#: config key -> ReproductionConfig field ([plant] goes to JointParams)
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


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "reproduce",
        help="regenerate every simulation figure of the paper with a claims-vs-measured report",
        description=(
            "Regenerate the paper's simulation figures (Figs. 3-12) and the fixed-time "
            "property figure, the CSV data behind them, summary.json, resolved_config.toml "
            "and a self-contained report.html with the claims table (paper value, flexjoint "
            "value, verdict). The plans of the figures are the paper's (eqs. 56, 58, Table 2); "
            "T_s is 1 s and 2 s as in Figs. 9-12."),
    )
    p.add_argument("--out", default="flexjoint-reproduction", metavar="DIR",
                   help="output folder (default ./flexjoint-reproduction; created if missing). "
                        "A folder holding a reproduction of the same inputs is rewritten in "
                        "place (same files); one of other inputs is refused unless --force")
    p.add_argument("--force", action="store_true",
                   help="replace a finished reproduction of other inputs in --out (written "
                        "aside and swapped in at the end: an interrupted run leaves the old "
                        "one untouched)")
    add_options(p, "reproduce", REPRODUCE_OPTIONS, helps={
        "output.format": "figure file format (the report always embeds PNG)",
        "pso.seed": "seed of the PSO run (recorded in the report)",
        "pso.iterations": "PSO iterations (absent: 60, --quick 15)",
        "simulation.dt": "step of the tracking simulations (absent: 5e-4 s, --quick 2e-3 s)",
        "simulation.duration": "horizon of the tracking simulations, 3-60 s (absent: 6 s, "
                               "--quick 5 s)",
        "simulation.method": "integrator of the tracking runs: rk4-zoh-compiled, "
                             "rk4-compiled, rk4-zoh or rk4 (each cross-checked with the other "
                             "of rk4-zoh/rk4)",
    })
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.add_argument("--json", action="store_true",
                   help="print a JSON index of the written files and the verdict counts")
    add_config_option(p)
    p.set_defaults(handler=_reproduce)


def _read_config(args) -> tuple[dict, dict | None, dict]:
    """(ReproductionConfig overrides, [plant] values or None, the resolved configuration).

    Only values set in ``--config`` or on the command line override the reproduction's
    own mode defaults (``--quick`` changes dt, horizon and PSO iterations).
    """
    from flexjoint.cli._common import set_keys

    resolved = apply_config(args, "reproduce")
    chosen = set_keys(args)
    overrides: dict = {}
    plant = None
    if args.method not in _METHODS:
        name = ("--method" if "method" in getattr(args, "_explicit_options", ())
                else "[simulation] method in the config file")
        raise InvalidParameterError(
            f"{name} {args.method!r} cannot run the reproduction; use one of "
            f"{', '.join(_METHODS)} (the report cross-checks rk4-zoh against rk4)")
    method, compiled = _METHODS[args.method]
    overrides["method"] = method
    for (section, key) in chosen:
        value = resolved[section].get(key)
        if section == "plant":
            plant = {**(plant or {}), key: value}
        elif (section, key) in _CONFIG_FIELDS:
            overrides[_CONFIG_FIELDS[(section, key)]] = value
    overrides["seed"] = args.seed
    _check_stability(resolved["plant"], overrides.get("dt_s") or (2e-3 if args.quick else 5e-4),
                     "dt_s" in overrides)
    return overrides, plant, {"resolved": resolved, "compiled": compiled}


def _check_stability(plant: dict, dt: float, explicit: bool) -> None:
    """Refuse up front a plant too stiff for the fixed RK4 step (it would diverge or, with a
    tiny step, never finish): ``dt * ω_max <= 2√2``, ``ω_max² = K (1/J_m + 1/J_l)``."""
    w = math.sqrt(plant["K"] * (1.0 / plant["J_m"] + 1.0 / plant["J_l"]))
    limit = 2.0 * math.sqrt(2.0) / w
    if dt > limit:
        src = "--dt" if explicit else "the default step"
        raise InvalidParameterError(
            f"{src} {dt:g} s is beyond the fixed-step RK4 stability limit {limit:.3g} s of "
            f"this plant (ω_max = {w:.4g} rad/s from K, J_m, J_l); pass --dt <= "
            f"{limit / 4:.3g} s (the run then takes ~{dt / (limit / 4):.3g}x longer) or a "
            "softer plant")


class _Progress:
    """A tqdm bar on stderr (terminal only) for ``progress(stage, fraction)`` callbacks."""

    def __init__(self, enabled: bool):
        self.enabled = enabled and sys.stderr.isatty()
        self.bar = None
        if self.enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=100, desc="reproduce", unit="%", file=sys.stderr,
                            dynamic_ncols=True, leave=False,
                            bar_format="{desc} {percentage:3.0f}%|{bar}| {elapsed}{postfix}")
            import threading

            # the elapsed time ticks between callbacks (a long stage is not a hung one)
            self._stop = threading.Event()
            self._lock = threading.Lock()
            self._ticker = threading.Thread(target=self._tick, daemon=True)
            self._ticker.start()

    def _tick(self) -> None:
        while not self._stop.wait(0.5):
            with self._lock:
                self.bar.refresh()

    def __call__(self, stage: str, fraction: float) -> None:
        if self.bar is not None:
            with self._lock:
                self.bar.update(max(0.0, 100.0 * fraction - self.bar.n))
                self.bar.set_postfix_str(stage, refresh=True)

    def done(self) -> None:
        if self.bar is not None:
            self._stop.set()
            self._ticker.join()
            self.bar.close()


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


def _arms(quick: bool):
    """The multi-link arm study (flexjoint.experiments.arms), JSON-ready or ``{"error": ...}``."""
    try:
        from flexjoint.experiments.arms import arms_summary

        return arms_summary(quick=quick)
    except Exception as exc:  # noqa: BLE001 - reported, not hidden
        return {"error": f"arms_summary failed: {type(exc).__name__}: {exc}"}


def _arm_vibration(quick: bool):
    """Vibration-free arm motion (flexjoint.experiments.arm_compare) or ``{"error": ...}``."""
    try:
        from flexjoint.experiments.arm_compare import arm_vibration_summary

        return arm_vibration_summary(quick=quick)
    except Exception as exc:  # noqa: BLE001 - reported, not hidden
        return {"error": f"arm_vibration_summary failed: {type(exc).__name__}: {exc}"}


def _digital(quick: bool):
    """The digital study's fast form (flexjoint.experiments.digital) or ``{"error": ...}``."""
    try:
        from flexjoint.experiments.digital import digital_summary

        return digital_summary(quick=quick, timed=False)   # summary.json: no wall times
    except Exception as exc:  # noqa: BLE001 - reported, not hidden
        return {"error": f"digital_summary failed: {type(exc).__name__}: {exc}"}


def _digital_part(quick: bool, progress=None):
    """:func:`_digital` with a ``progress(fraction)`` callback (a :class:`_Job` part)."""
    note = progress or (lambda frac: None)
    note(0.0)
    out = _digital(quick)
    note(1.0)
    return out


def _warm_montecarlo(quick: bool, progress=None) -> None:
    """Compile the kernels of the "beyond" Monte Carlo into numba's on-disk cache: a tiny
    run of the same study (2 samples, 3.5 s), in a worker forked at the start. A kernel
    compiles in a fresh process in well under half the CPU time it takes in this one once
    the paper's kernels are compiled here (the lanes kernel: ~15 s against ~38 s measured);
    the Monte Carlo then loads it from the cache. Nothing it computes is kept."""
    from flexjoint.models.params import JointParams
    from flexjoint.studies.montecarlo import MonteCarloConfig, run_montecarlo

    try:
        run_montecarlo(MonteCarloConfig(n_samples=2, t_end=3.5, dt=2e-3 if quick else 1e-3,
                                        chunk_size=2, integrator="rk4"),
                       params=JointParams.paper(), seed=0)
    except Exception:  # noqa: BLE001 - a warm-up only: the Monte Carlo itself reports
        pass
    if progress is not None:
        progress(1.0)


def _arm_studies(quick: bool, progress=None, *, sections: bool = False) -> tuple:
    """``(arms, arm_vibration)``: the two multi-link arm studies of "beyond" (JSON-ready);
    ``sections=True`` adds their report sections (:func:`report.arm_sections`, figures
    drawn) as a third item."""
    note = progress or (lambda frac: None)
    note(0.0)
    arms = _arms(quick)
    note(0.35)
    vib = _arm_vibration(quick)
    note(0.6)
    arms, vib = json.loads(json.dumps((arms, vib), default=json_default))
    if not sections:
        return arms, vib
    from flexjoint.presentation import report

    drawn = report.arm_sections(arms, vib)
    note(1.0)
    return arms, vib, drawn


def _beyond(quick: bool, seed: int, note=None, arm_studies=None, digital=None):
    """The 'beyond the paper' summary of flexjoint.experiments.beyond, JSON-ready.

    An extension must not take the paper's reproduction down with it: a failure is
    returned as ``{"error": ...}`` and shown as such in the report and summary.json.
    ``arm_studies()`` returns ``(arms, arm_vibration)`` and ``digital()`` the digital study
    (default: computed here, after the single-joint studies; the CLI computes them in
    parallel workers).
    """
    try:
        from flexjoint.experiments.beyond import beyond_summary
    except ImportError as exc:
        return {"error": f"flexjoint.experiments.beyond is not available ({exc})"}
    note = note or (lambda stage, frac: None)
    try:
        res = beyond_summary(quick=quick, seed=seed,
                             progress=lambda s, f: note(f"beyond: {s}", 0.72 * f))
    except Exception as exc:  # noqa: BLE001 - reported, not hidden
        return {"error": f"beyond_summary failed: {type(exc).__name__}: {exc}"}
    d = res.to_dict() if hasattr(res, "to_dict") else res
    d = dict(d)
    note("beyond: multi-link arms", 0.72)
    if arm_studies is None:
        arms, vib = _arm_studies(quick, lambda f: note(
            "beyond: multi-link arms" if f < 0.5 else "beyond: vibration-free arm motion",
            0.72 + 0.28 * f))
    else:
        arms, vib = arm_studies()[:2]
    d["arms"] = arms
    d["arm_vibration"] = vib
    d["digital"] = _digital(quick) if digital is None else digital()
    try:
        d = json.loads(json.dumps(d, default=json_default))
        _check_finite(d, "beyond")
    except (TypeError, ValueError) as exc:
        return {"error": f"beyond_summary returned unusable data: {exc}"}
    return d


def write_reproduction(out: str | Path, *, fmt: str = "png", quick: bool = False,
                       seed: int = 2024, link_length_m: float | None = None,
                       beyond: bool = True, progress=None, overrides: dict | None = None,
                       plant: dict | None = None, config_file: str | None = None,
                       compiled: bool = True, resolved: dict | None = None,
                       force: bool = False, parallel: bool | None = None) -> dict:
    """Run the reproduction and write every file into ``out``; return the file index.

    ``overrides`` are further :class:`ReproductionConfig` fields, ``plant`` changes to
    :meth:`JointParams.paper` (both from ``--config``; ``config_file`` is recorded);
    ``compiled`` selects the compiled kernels. ``resolved`` (the CLI's resolved
    configuration) is completed with the values the run actually used and written as
    ``resolved_config.toml``: ``flexjoint reproduce --config DIR/resolved_config.toml``
    replays the run. ``out`` follows the owned-folder rule (:func:`flexjoint._io.staged_folder`):
    a reproduction of the same inputs is rewritten in place, one of other inputs is refused
    unless ``force`` (then replaced atomically at the end), another command's is refused.
    ``parallel``: draw the paper's figures and run the multi-link arm studies in forked
    worker processes beside the rest (default ``None``: when >= 2 cores and ``fork`` are
    available); the files are the same either way.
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

    # the folder holds one reproduction: another seed/setting is refused unless force (then
    # written into a fresh staging folder and swapped in at the end: never a mix); another
    # command's is refused
    identity = _canonical_identity(fmt=fmt, quick=quick, seed=seed, link_length_m=link_length_m,
                                   beyond=beyond, overrides=overrides, plant=plant,
                                   compiled=compiled)   # not the config file's path: a
    # replay from resolved_config.toml is the same study (same manifest)
    with staged_folder(out, command="reproduce", identity=identity, seed=seed,
                       replace=force) as claim:
        try:
            index = _write_reproduction(claim.path, fmt=fmt, quick=quick, seed=seed,
                                        link_length_m=link_length_m, beyond=beyond,
                                        progress=progress, overrides=overrides, plant=plant,
                                        config_file=config_file, compiled=compiled,
                                        resolved=resolved, parallel=parallel)
        finally:        # before the staging folder goes: no worker writes into it after
            _stop_workers()
    index["out"] = str(out)
    return index


def _canonical_identity(**options) -> dict:
    from flexjoint._version import __version__

    return json.loads(json.dumps({**options, "version": __version__}, sort_keys=True,
                                 default=json_default))


def _usable_cores() -> int:
    import os

    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _workers_available() -> bool:
    """Parallel workers pay on >= 2 cores and need ``fork`` (a worker starts in
    milliseconds with everything imported; ``spawn`` would import it all again)."""
    import multiprocessing

    return _usable_cores() >= 2 and "fork" in multiprocessing.get_all_start_methods()


def _die_with_parent() -> None:
    """Linux: the worker is killed when its parent dies (``PR_SET_PDEATHSIG``), so a killed
    reproduction leaves no orphan holding the folder lock or blocked on its result pipe."""
    import os
    import signal

    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):      # not Linux: the pipe's EOF still ends the worker
        return
    if os.getppid() == 1:                  # the parent died before prctl took effect
        os._exit(1)


def _in_child(conn, fn, args, recv=None) -> None:
    import signal
    import traceback

    # Ctrl-C reaches the whole process group: the parent decides (it stops its workers and
    # ends with 130); a worker that raised KeyboardInterrupt would be re-run in-process
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if recv is not None:     # the parent's end, inherited at fork: closed, so that a dead
        recv.close()         # parent makes send() fail instead of blocking
    _die_with_parent()

    def progress(frac: float) -> None:
        conn.send(("progress", float(frac)))

    try:
        conn.send(("done", fn(*args, progress=progress)))
    except BaseException:  # noqa: BLE001 - sent to the parent, which reruns it in-process
        conn.send(("error", traceback.format_exc()))
    finally:
        conn.close()


#: the workers of the running reproduction (stopped by :func:`_stop_workers`)
_LIVE: list = []


def _stop_workers() -> None:
    """Terminate the forked workers still running (an interrupted or failed run): the
    process may end with ``os._exit``, which would leave them writing on as orphans."""
    while _LIVE:
        job = _LIVE.pop()
        proc = job.proc
        if proc is not None and proc.is_alive():
            proc.terminate()
            proc.join(5.0)
            if proc.is_alive():
                proc.kill()
                proc.join(1.0)


class _Job:
    """``fn(*args, progress=callable(fraction))`` in a forked worker process, or in this one.

    The worker's progress reaches ``progress`` through a pipe (a reader thread); the result
    comes back pickled. A worker that fails or dies is run again in this process, so a
    genuine error is raised here with its own traceback. ``parallel=False``: ``fn`` runs
    in this process, at once (``lazy=False``) or at :meth:`result` (``lazy=True``).
    """

    def __init__(self, fn, args: tuple, progress, *, parallel: bool, lazy: bool = False):
        self.fn, self.args, self.progress = fn, args, progress
        self.proc = None
        self._value = None
        self._done = False
        self.seconds = 0.0
        self._t0 = time.perf_counter()
        if parallel:
            import multiprocessing
            import threading
            import warnings

            ctx = multiprocessing.get_context("fork")
            _LIVE.append(self)
            recv, send = ctx.Pipe(duplex=False)
            with warnings.catch_warnings():   # Python >= 3.12 warns on fork with threads:
                warnings.simplefilter("ignore", DeprecationWarning)  # the worker starts none
                self.proc = ctx.Process(target=_in_child, args=(send, fn, args, recv),
                                        daemon=True)
                self.proc.start()
            send.close()
            self._reply: list = []
            self._reader = threading.Thread(target=self._read, args=(recv,), daemon=True)
            self._reader.start()
        elif not lazy:
            self._run_here()

    def _read(self, conn) -> None:
        try:
            while True:
                kind, value = conn.recv()
                if kind == "progress":
                    self.progress(value)
                else:
                    self._reply.append((kind, value))
                    self.seconds = time.perf_counter() - self._t0
                    return
        except (EOFError, OSError):
            self._reply.append(("error", "the worker process ended without a result"))
        finally:
            conn.close()

    def _run_here(self) -> None:
        t0 = time.perf_counter()
        self._value = self.fn(*self.args, progress=self.progress)
        self.seconds = time.perf_counter() - t0
        self._done = True

    def result(self):
        if not self._done and self.proc is not None:
            self._reader.join()
            self.proc.join()
            kind, value = self._reply[0]
            if kind == "done":
                self._value, self._done = value, True
        if not self._done:
            self._run_here()
        return self._value


class _Parts:
    """One progress bar for parts that run side by side: the bar shows the weighted sum
    of the parts' fractions (weights ~ their warm CPU seconds), the text the main
    process's stage and what runs beside it."""

    def __init__(self, note, weights: dict[str, float]):
        import threading

        self.note = note
        self.weights = dict(weights)
        self.done = dict.fromkeys(weights, 0.0)
        self.started: set[str] = set()
        self.text = ""
        self.beside: dict[str, str] = {}
        self.lock = threading.Lock()

    def __call__(self, part: str, frac: float, text: str | None = None) -> None:
        with self.lock:
            self.done[part] = min(1.0, max(self.done[part], float(frac)))
            self.started.add(part)
            if text is not None:
                self.text = text
            total = sum(self.weights[k] * v for k, v in self.done.items())
            shown = self.text
            side = [t for k, t in self.beside.items()
                    if k in self.started and self.done[k] < 1.0 and t not in shown]
            if side:
                shown += " (and " + ", ".join(side) + ")"
            self.note(shown, 0.99 * total / sum(self.weights.values()))


def _paper_figures(out: Path, figures: dict, fmt: str, progress) -> dict:
    """Draw the paper's figures, write them and their CSV files into ``out``; return the
    file names, the PNG bytes and the report's compact base64 PNG per figure."""
    from flexjoint.presentation import report
    from flexjoint.presentation.plotting import paper as plotting

    files: dict[str, list[str]] = {}
    images: dict[str, bytes] = {}
    embedded: dict[str, str] = {}
    for i, (key, fd) in enumerate(figures.items()):
        progress(i / len(figures))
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
        embedded[key] = report.embedded_png(png)
    progress(1.0)
    return {"files": files, "images": images, "embedded": embedded}


#: the parts of a run and their progress weights (warm CPU seconds on a quiet machine)
_WEIGHTS = {"compute": 2.0, "figures": 8.5, "beyond": 2.5, "arms": 3.5, "digital": 1.5,
            "studies": 2.5, "page": 1.5}


def _write_reproduction(out: Path, *, fmt, quick, seed, link_length_m, beyond, progress,
                        overrides, plant, config_file, compiled, resolved,
                        parallel=None) -> dict:
    from flexjoint.experiments.reproduction import ReproductionConfig, run_reproduction
    from flexjoint.presentation import report

    t_start = time.perf_counter()
    workers = _workers_available() if parallel is None else bool(parallel)
    weights = dict(_WEIGHTS) if beyond else {k: v for k, v in _WEIGHTS.items()
                                             if k in ("compute", "figures", "page")}
    note = _Parts(progress or (lambda stage, frac: None), weights)
    note.beside = {"figures": "drawing the paper's figures", "arms": "multi-link arms",
                   "digital": "digital-controller study"}
    # the arm studies and the digital study (and, cold, their kernels' compilation: the
    # largest part of a first run) start first, each in its worker, beside all else; they
    # fork before this process runs a parallel kernel (numba's thread pool is not fork-safe)
    arm_job = (_Job(functools.partial(_arm_studies, sections=True), (quick,),
                    lambda f: note("arms", f), parallel=workers, lazy=True)
               if beyond else None)
    digital_job = (_Job(_digital_part, (quick,), lambda f: note("digital", f),
                        parallel=workers, lazy=True) if beyond else None)
    # with workers: the Monte Carlo's kernels compile beside the paper's (a fresh process)
    warm_job = (_Job(_warm_montecarlo, (quick,), lambda f: None, parallel=True, lazy=True)
                if beyond and workers else None)
    from flexjoint.models.params import JointParams

    opts = {"seed": seed, **(overrides or {})}
    cfg = ReproductionConfig(quick=quick, link_length_m=link_length_m, **opts)
    params = JointParams.paper().replace(**plant) if plant else JointParams.paper()
    data = run_reproduction(cfg, params=params, progress=lambda s, f: note("compute", f, s),
                            compiled=compiled)
    note("compute", 1.0)
    stages = {"compute_s": time.perf_counter() - t_start}
    fig_job = _Job(_paper_figures, (out, data.figures, fmt),
                   lambda f: note("figures", f, None if workers else "figures of the paper"),
                   parallel=workers)
    claims_csv = io.StringIO()
    w = csv.writer(claims_csv, lineterminator="\n")
    w.writerow(["id", "where", "claim", "paper", "flexjoint", "verdict", "detail"])
    for c in data.claims:
        w.writerow([c.id, c.where, c.claim, c.paper, c.flexjoint, c.verdict, c.detail])
    atomic_write_text(out / "claims.csv", claims_csv.getvalue())
    beyond_data = None
    studies = None
    if beyond:
        t_b = time.perf_counter()
        if warm_job is not None:
            warm_job.result()       # the Monte Carlo's kernels are in the cache (or: compile)
        beyond_data = _beyond(quick, cfg.seed,
                              lambda s, f: note("beyond", f / 0.72, s) if f < 0.72
                              else note("beyond", 1.0, s),
                              arm_studies=arm_job.result, digital=digital_job.result)
        note("arms", 1.0)
        note("digital", 1.0)
        stages["beyond_s"] = time.perf_counter() - t_b
        t_r = time.perf_counter()
        if "error" not in beyond_data:
            studies = report.beyond_studies(     # draws the beyond figures
                beyond_data, progress=lambda f: note("studies", f,
                                                     "report: figures of 'beyond the paper'"),
                arms=arm_job.result()[2])          # the arm sections: drawn in the worker
        note("studies", 1.0)
        stages["beyond_figures_s"] = time.perf_counter() - t_r
    t_w = time.perf_counter()
    figs = fig_job.result()
    note("figures", 1.0)
    stages["figures_and_csv_s"] = fig_job.seconds
    if workers:
        stages["waiting_for_figures_s"] = time.perf_counter() - t_w
    files = figs["files"]
    written = [n for key in data.figures for n in files[key]] + ["claims.csv"]
    t_r = time.perf_counter()
    vers = report.versions()
    summary = data.to_dict()
    # wall-clock times live in timings.json, so that summary.json (like every CSV and
    # figure) is bit-identical for the same inputs and seed
    computation_times = summary.pop("timings_s", {})
    summary["versions"] = vers
    summary["files"] = files
    summary["config_file"] = config_file
    if beyond_data is not None:
        summary["beyond"] = beyond_data
    summary = json.loads(json.dumps(summary, default=json_default))
    _check_finite(summary)
    atomic_write_json(out / "summary.json", summary)
    written.append("summary.json")
    note("page", 0.0, "report: the page")
    page = report.render_report(data, figs["images"], files=files, run_time_s=None,
                                versions_info=vers, beyond=beyond_data,
                                stage_times_s=stages, studies=studies,
                                embedded=figs["embedded"])
    stages["report_s"] = time.perf_counter() - t_r
    # the one run time (everything up to the finished page): the page, timings.json and
    # the command's last line show it
    run_time = time.perf_counter() - t_start
    page = page.replace(report.RUN_TIME_MARK, f"{run_time:.1f}")
    timings = {"run_time_s": run_time, "stage_times_s": stages,
               "computation_times_s": computation_times,
               "parallel_workers": bool(workers)}
    atomic_write_json(out / "timings.json", timings)
    written.append("timings.json")
    atomic_write_text(out / "report.html", page)
    written.append("report.html")
    if resolved is not None:
        from flexjoint.config import RESOLVED_FILENAME, save_resolved

        save_resolved(out, _used_config(resolved, cfg, params, fmt, beyond, compiled))
        written.append(RESOLVED_FILENAME)
    verdicts: dict[str, int] = {}
    for c in data.claims:
        verdicts[c.verdict] = verdicts.get(c.verdict, 0) + 1
    index = {"out": str(out), "files": written, "verdicts": verdicts,
             "run_time_s": run_time}
    if beyond_data is not None and "error" in beyond_data:
        index["beyond_error"] = beyond_data["error"]
    return index


def _used_config(resolved: dict, cfg, params, fmt: str, beyond: bool, compiled: bool) -> dict:
    """The resolved configuration with the values the run used (mode defaults filled in)."""
    import copy

    out = copy.deepcopy(resolved)
    out["plant"] = params.to_dict()
    for (section, key), field in _CONFIG_FIELDS.items():
        if key in out.get(section, {}):
            out[section][key] = getattr(cfg, field)
    inverse = {v: k for k, v in _METHODS.items()}
    out["simulation"]["method"] = inverse[(cfg.method, compiled)]
    out["output"]["format"] = fmt
    out["reproduce"] = {"quick": cfg.quick, "beyond": beyond,
                        "link_length_m": cfg.link_length_m}
    return out


def _reproduce(args) -> int:
    from flexjoint.cli._common import check_out_name

    check_out_name(args.out)            # before the compile notice: one line for bad input
    overrides, plant, extra = _read_config(args)
    if extra["compiled"]:
        from flexjoint.cli._compile_notice import compile_notice

        compile_notice("reproduce", quiet=args.quiet or args.json)
    prog = _Progress(not args.quiet)
    try:
        index = write_reproduction(args.out, fmt=args.format, quick=bool(args.quick),
                                   seed=args.seed, link_length_m=args.link_length,
                                   beyond=bool(args.beyond), progress=prog,
                                   overrides=overrides, plant=plant, config_file=args.config,
                                   compiled=extra["compiled"], resolved=extra["resolved"],
                                   force=bool(args.force))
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
