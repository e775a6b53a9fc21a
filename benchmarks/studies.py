"""Benchmarks of the studies (issue 13 items 2-5): Monte Carlo wall time and memory, Dask.

Usage::

    python benchmarks/studies.py [--sizes 1000,10000,100000] [--sweep-sizes 1000,10000]
                                 [--dask-samples N] [--diy-subset N] [--json FILE]

Prints the table of issue 13 (Monte Carlo and sweep wall/peak memory per size, the DIY ratio
at 10^4, Dask 1 and 2 workers vs local, the killed-worker test) and writes these JSON keys
(``benchmarks/run.py --cases montecarlo_1000,...`` runs the same functions):

``montecarlo_1000``   {flexjoint_s, wall_s, cpu_s, in_process_s}
    ``flexjoint montecarlo --samples 1000`` (both controllers, defaults, no ``--out``) in
    fresh processes with a warm JIT cache (one untimed warm-up run first): the median wall
    of 5 rounds, and min/median/max of the wall and of the CPU seconds (user + system: the
    machine is shared, so CPU is the comparable number). Target <= 2 s. The children keep a
    byte-code cache (:data:`PYCACHE`), as an installed package does.
``montecarlo_out_1000`` {flexjoint_s, cpu_s}
    The same with ``--out DIR`` (chunk files, summary.json, the histogram figure).
``montecarlo_<N>``   {flexjoint_s, cpu_s, peak_memory_mb, samples}
    The same with ``--samples N`` for every N of ``--sizes`` in a fresh process; peak
    memory = the process's maximum resident set size. Targets (10^5) <= 120 s, <= 1 GB.
``per_run_us``        {fixed_time, finite_time, *_cpu_spread, *_wall_spread}
    µs per run of the study's reduced batch (256 runs of ``simulate(plant_batch, ...,
    reduce=...)``, 2 kHz zero-order hold, 6 s) on one thread, fresh process, warm cache:
    the median CPU µs of 5 rounds (the wall on a shared machine is CPU x the load's share),
    and min/median/max of the CPU and the wall.
``sweep_<N>``        {flexjoint_s, peak_memory_mb, runs}
    ``flexjoint sweep --random plant.K=uniform:80:160 --samples N`` (track's defaults: the
    fixed-time law, rk4-zoh-compiled at 5e-4 s, 5 s) for every N of ``--sweep-sizes``.
``dask_100000``       {flexjoint_s, ratio_local, workers, samples, local_s, scaling}
    ``--executor dask --workers 2`` on ``--dask-samples`` samples (default: the largest
    size) against ``--executor local`` on the same samples; ``ratio_local`` = dask / local
    wall (target <= 1.15); ``scaling``: the 1 -> 2 worker rows (and local).
``dask_scaling_<N>``  the same rows (1 and 2 workers, local) at ``--scaling-samples``.
``study_kernels_per_run`` {fixed_time_dop853_ms, finite_time_rk4_ms, fixed_time_rk4_ms, ...}
    Per-run cost of a reduced chunk on one thread, through ``simulate(..., reduce=True)``
    (40 runs of the default study, 6 s, default disturbance, x0 at rest; median of 5 rounds
    of best-of-2): the continuous laws (``sample_time=0``) as ``solver="auto"`` runs them
    (fixed-time: ``study_dop853_batch``; finite-time: ``study_rk4_batch``), the fixed-time
    law on ``study_rk4_batch`` (its fallback), and both laws as the study runs them by
    default (2 kHz, ``study_zoh_batch``), with the mean right-hand-side evaluations per run.
``dask_killed_worker`` {passed, wall_s}
    ``tests/test_dask.py::test_killed_worker_study_completes_identically`` (a real
    LocalCluster of 2 worker processes, one SIGKILLed mid-run; the study completes with
    bit-identical numbers).
``study_diy_10000``   {ratio_diy, diy_s_estimated, flexjoint_s, subset}
    The do-it-yourself study: ``multiprocessing.Pool(2)`` over ``scipy.integrate.solve_ivp``
    (LSODA rtol 1e-8, plain-Python right-hand side of ``benchmarks/run.py`` plus the same
    17-sinusoid + step disturbance) for the fixed-time controller, timed on
    ``--diy-subset`` samples and scaled linearly to 10,000; flexjoint = ``flexjoint
    montecarlo --controller fixed-time --samples N`` (``--diy-fj-samples``, default 10,000,
    scaled linearly to 10,000 when smaller). Target >= 50. The finite-time controller is
    left out of the DIY: with the disturbance, one ``solve_ivp`` run of it (RK45, max_step
    1 ms) did not finish in 9.5 min on this machine (the law is not Lipschitz).

Timings depend on the machine's load: the JSON records ``os.getloadavg()`` before each case.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_CHILD = """
import resource, sys, time
t0 = time.perf_counter()
from flexjoint.cli import main
rc = main(sys.argv[1:])
wall = time.perf_counter() - t0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
print(f"@@BENCH {rc} {wall} {peak}", file=sys.stderr)
"""

#: the byte-code cache of the children (an installed package has one; a checkout run with
#: PYTHONDONTWRITEBYTECODE recompiles ~60 modules per process, 0.5 s of its start-up)
PYCACHE = Path(os.environ.get("TMPDIR", "/tmp")) / "flexjoint-bench-pycache"


def child_env() -> dict:
    env = dict(os.environ)
    env.setdefault("MPLBACKEND", "Agg")
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    env["PYTHONPYCACHEPREFIX"] = str(PYCACHE)
    return env


def run_cli(argv: list[str]) -> dict:
    """``flexjoint ARGV`` in a fresh process: wall (outside and in-process), CPU seconds
    (user + system of the child), peak RSS."""
    env = child_env()
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", _CHILD, *argv], capture_output=True,
                          text=True, env=env, check=False)
    outside = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    line = [x for x in proc.stderr.splitlines() if x.startswith("@@BENCH")]
    if proc.returncode != 0 or not line:
        raise RuntimeError(f"flexjoint {' '.join(argv)} failed: {proc.stderr[-2000:]}")
    _, rc, wall, peak = line[-1].split()
    if rc != "0":
        raise RuntimeError(f"flexjoint {' '.join(argv)} exited {rc}: {proc.stderr[-2000:]}")
    return {"wall_s": outside, "in_process_s": float(wall), "cpu_s": cpu,
            "peak_memory_mb": float(peak), "stdout": proc.stdout}


def _spread(values: list[float]) -> dict:
    v = sorted(values)
    return {"min": v[0], "median": v[len(v) // 2], "max": v[-1]}


def load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


MC = ["montecarlo", "--quiet", "--json"]


def case_montecarlo_1000(rounds: int = 5) -> dict:
    """``flexjoint montecarlo --samples 1000`` (no ``--out``: no figure), fresh processes:
    the median wall of ``rounds`` runs after a warm-up, with min/max and CPU seconds."""
    run_cli([*MC, "--samples", "1000"])                      # warm the JIT and pyc caches
    rs = [run_cli([*MC, "--samples", "1000"]) for _ in range(rounds)]
    wall, cpu = _spread([r["wall_s"] for r in rs]), _spread([r["cpu_s"] for r in rs])
    return {"flexjoint_s": wall["median"], "wall_s": wall, "cpu_s": cpu,
            "in_process_s": _spread([r["in_process_s"] for r in rs]),
            "peak_memory_mb": max(r["peak_memory_mb"] for r in rs), "rounds": rounds,
            "target_s": 2.0}


def case_montecarlo_out_1000() -> dict:
    """The same with ``--out DIR`` (chunks, summary.json and the histogram figure)."""
    import shutil
    import tempfile

    d = Path(tempfile.mkdtemp(prefix="fj-mc-bench-"))
    try:
        r = run_cli([*MC, "--samples", "1000", "--out", str(d / "run")])
    finally:
        shutil.rmtree(d, ignore_errors=True)
    return {"flexjoint_s": r["wall_s"], "cpu_s": r["cpu_s"],
            "peak_memory_mb": r["peak_memory_mb"]}


_PER_RUN = """
import json, sys, time, warnings
import numpy as np
import numba
from flexjoint import simulate
from flexjoint.models.params import JointParams
from flexjoint.studies import montecarlo as mc
B, rounds = int(sys.argv[1]), int(sys.argv[2])
numba.set_num_threads(1)
P = JointParams.paper()
cfg = mc.MonteCarloConfig()
ref = mc.default_reference()
inputs = mc.sample_inputs(cfg, P, np.random.default_rng(0), B)
plants, dists = mc.plant_batch(P, inputs), mc.disturbance_batch(cfg, inputs)
kw = mc._simulate_kwargs(cfg, ref)
out = {}
for name, ctrl in mc.default_controllers().items():
    def f():
        return simulate(plants, ctrl, ref, model=P, disturbance=dists, on_failure="flag", **kw)
    f()
    ts, cs = [], []
    for _ in range(rounds):
        t, c = time.perf_counter(), time.process_time()
        f()
        ts.append(1e6 * (time.perf_counter() - t) / B)
        cs.append(1e6 * (time.process_time() - c) / B)
    out[name] = {"wall": sorted(ts), "cpu": sorted(cs)}
print(json.dumps(out))
"""


def case_per_run(runs: int = 256, rounds: int = 5) -> dict:
    """µs per run of the study's reduced batch (``simulate(plant_batch, ..., reduce=...)``,
    the default 2 kHz model, 6 s, both laws) on one thread, fresh process, warm cache;
    min/median/max over ``rounds``."""
    proc = subprocess.run([sys.executable, "-c", _PER_RUN, str(runs), str(rounds)],
                          capture_output=True, text=True, env=child_env(), check=True)
    data = json.loads(proc.stdout.strip().splitlines()[-1])
    out: dict = {"runs": runs, "threads": 1, "rounds": rounds}
    for law, d in data.items():
        key = law.replace("-", "_")
        out[key] = _spread(d["cpu"])["median"]
        out[f"{key}_cpu_spread"] = _spread(d["cpu"])
        out[f"{key}_wall_spread"] = _spread(d["wall"])
    return out


def case_montecarlo_large(n: int) -> dict:
    r = run_cli([*MC, "--samples", str(n)])
    out = {"flexjoint_s": r["wall_s"], "cpu_s": r["cpu_s"],
           "peak_memory_mb": r["peak_memory_mb"], "samples": n}
    if n >= 100_000:
        out.update(target_s=120.0, target_memory_mb=1024.0)
    return out


def case_sweep(n: int) -> dict:
    r = run_cli(["sweep", "--random", "plant.K=uniform:80:160", "--samples", str(n),
                 "--quiet", "--json"])
    return {"flexjoint_s": r["wall_s"], "peak_memory_mb": r["peak_memory_mb"], "runs": n}


def case_dask(n: int, local_s: float | None, workers_list=(1, 2)) -> dict:
    rows = []
    for workers in workers_list:
        r = run_cli([*MC, "--samples", str(n), "--executor", "dask", "--workers", str(workers)])
        rows.append({"workers": workers, "flexjoint_s": r["wall_s"],
                     "cpu_s_client": r["cpu_s"],
                     "peak_memory_mb_client": r["peak_memory_mb"]})
    if local_s is None:
        local_s = run_cli([*MC, "--samples", str(n)])["wall_s"]
    two = rows[-1]["flexjoint_s"]
    for row in rows:
        row["ratio_local"] = row["flexjoint_s"] / local_s
    return {"flexjoint_s": two, "ratio_local": two / local_s, "local_s": local_s,
            "samples": n, "workers": workers_list[-1], "scaling": rows, "target_ratio": 1.15}


def case_killed_worker() -> dict:
    t = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           str(ROOT / "tests" / "test_dask.py"), "-k",
                           "killed_worker_study_completes_identically"],
                          capture_output=True, text=True, cwd=ROOT, check=False)
    return {"passed": proc.returncode == 0, "wall_s": time.perf_counter() - t,
            "summary": (proc.stdout.strip().splitlines() or [""])[-1]}


def case_kernels(rounds: int = 5, runs: int = 40) -> dict:
    """Per-run cost of a reduced Monte Carlo chunk on one thread, through the one door
    (``simulate(..., reduce=...)`` on the study kernels; see the module docstring)."""
    import numba
    import numpy as np

    from flexjoint import JointParams, simulate
    from flexjoint.studies import montecarlo as mc

    old = numba.get_num_threads()
    numba.set_num_threads(1)
    P = JointParams.paper()
    ref, ctrls = mc.default_reference(), mc.default_controllers()
    cfg = mc.MonteCarloConfig(x0="rest_at_zero")
    B = runs
    inputs = mc.sample_inputs(cfg, P, np.random.default_rng(0), B)
    plants = list(mc.perturbed_plants(P, inputs))
    dists = [mc.sample_disturbance(cfg, inputs, i) for i in range(B)]
    kw = dict(model=P, disturbance=dists, t_span=(0.0, cfg.t_end), dt=cfg.dt,
              initial_condition=cfg.x0, on_failure="flag", reduce=True)

    def run(ctrl, solver="auto"):
        def f():
            r = simulate(plants, ctrl, ref, solver=solver, **kw)
            return r.metadata["integrator_stats"]["n_rhs_evaluations"] / B
        return f

    cont = {k: c.with_sample_time(0.0) for k, c in ctrls.items()}
    cases = {"fixed_time_dop853": run(cont["fixed-time"]),
             "finite_time_rk4": run(cont["finite-time"]),
             "fixed_time_rk4": run(cont["fixed-time"], "rk4-compiled"),
             "fixed_time_zoh_2kHz": run(ctrls["fixed-time"]),
             "finite_time_zoh_2kHz": run(ctrls["finite-time"])}
    res: dict = {"runs": B, "threads": 1}
    try:
        for name, f in cases.items():
            res[f"{name}_n_rhs"] = f()            # compile / load, and the RHS count
        times: dict = {k: [] for k in cases}
        for _ in range(rounds):
            for name, f in cases.items():
                best = math.inf
                for _ in range(2):
                    t = time.perf_counter()
                    f()
                    best = min(best, time.perf_counter() - t)
                times[name].append(1e3 * best / B)
    finally:
        numba.set_num_threads(old)
    for name, v in times.items():
        v.sort()
        res[f"{name}_ms"] = v[len(v) // 2]
        res[f"{name}_ms_min"] = v[0]
    return res


# ------------------------------------------------------------------------ the DIY peer
def _diy_sample(args):
    """One Monte Carlo sample the do-it-yourself way: solve_ivp per controller."""
    import math as m

    import numpy as np
    from scipy.integrate import solve_ivp

    sys.path.insert(0, str(ROOT / "benchmarks"))
    import run as peers  # the plain-Python closed-loop RHS of benchmarks/run.py
    from flexjoint import JointParams

    (K, J_m, J_l, Mgl, step, t_step, w_sin, ph_sin, phases, amps, freqs, t_end, tol,
     t_f, x0) = args
    p = JointParams(K=K, J_m=J_m, J_l=J_l, Mgl=Mgl)
    out = []
    for kind, rtol, atol in (("fixed", 1e-8, 1e-12),):
        base, reference = peers.make_rhs(kind, p, peers_ref())

        def rhs(t, y, base=base):
            dy = base(t, y)
            d = step if t >= t_step else 0.0
            d += amps[0] * m.sin(w_sin * t + ph_sin)
            for a, w, ph in zip(amps[1:], freqs, phases, strict=True):
                d += a * m.sin(w * t + ph)
            dy[3] += d / J_m
            return dy

        y0 = list(x0) + ([0.0] if kind == "finite" else [])
        t_eval = np.linspace(0.0, t_end, int(round(t_end / 1e-3)) + 1)
        sol = solve_ivp(rhs, (0.0, t_end), y0, method="LSODA", rtol=rtol, atol=atol,
                        t_eval=t_eval)
        e1 = np.array([reference(t)[0] for t in sol.t]) - sol.y[2]
        E = sol.y[0] - sol.y[2]
        after = sol.t >= t_f
        above = np.flatnonzero(np.abs(e1) >= tol)
        conv = sol.t[above[-1] + 1] if above.size and above[-1] + 1 < sol.t.size else 0.0
        out.append((0.5 * (E[after].max() - E[after].min()), conv, float(np.abs(e1).max())))
    return out


def peers_ref():
    from flexjoint.studies.montecarlo import default_reference

    return default_reference()


def case_diy(subset: int, fj_samples: int) -> dict:
    import numpy as np

    from flexjoint import JointParams
    from flexjoint.simulation.problem import static_link_angle
    from flexjoint.studies.montecarlo import (
        MonteCarloConfig,
        _noise_frequencies,
        default_reference,
        sample_inputs,
    )

    cfg = MonteCarloConfig(n_samples=subset)
    p = JointParams.paper()
    x = sample_inputs(cfg, p, np.random.default_rng(0), subset)
    m = cfg.noise_components
    amps = [cfg.sin_amplitude] + [cfg.noise_rms * math.sqrt(2.0 / m)] * m
    ref = default_reference()
    th0 = float(ref.evaluate(np.float64(0.0), order=0)[0])
    jobs = []
    for i in range(subset):
        q = JointParams(K=float(x["K"][i]), J_m=float(x["J_m"][i]), J_l=float(x["J_l"][i]),
                        Mgl=float(x["Mgl"][i]))
        eta0 = float(static_link_angle(th0, q))
        jobs.append((q.K, q.J_m, q.J_l, q.Mgl, float(x["step_amplitude_Nm"][i]),
                     float(x["step_time_s"][i]), float(x["sin_frequency_rad_s"][i]),
                     float(x["sin_phase_rad"][i]), x["noise_phases_rad"][i].tolist(), amps,
                     _noise_frequencies(cfg).tolist(), cfg.t_end, cfg.tol, ref.t_f,
                     (eta0, 0.0, th0, 0.0)))
    ctx = multiprocessing.get_context("spawn")
    t = time.perf_counter()
    with ctx.Pool(2) as pool:
        pool.map(_diy_sample, jobs, chunksize=1)
    diy_subset_s = time.perf_counter() - t
    diy_10000 = diy_subset_s * 10_000 / subset
    fj = run_cli([*MC, "--controller", "fixed-time", "--samples", str(fj_samples)])["wall_s"]
    fj_10000 = fj * 10_000 / fj_samples
    return {"ratio_diy": diy_10000 / fj_10000, "diy_s_estimated": diy_10000,
            "diy_subset_s": diy_subset_s, "subset": subset, "flexjoint_s": fj_10000,
            "flexjoint_measured_s": fj, "flexjoint_samples": fj_samples,
            "note": f"fixed-time controller; DIY timed on {subset} samples (Pool(2), LSODA) "
                    f"and flexjoint on {fj_samples} samples, both scaled linearly to 10,000",
            "target_ratio": 50.0}


def table(res: dict) -> str:
    """The issue's table (markdown) from the results."""
    rows = ["| case | wall [s] | peak memory [MB] | note |", "|---|---|---|---|"]
    for key, r in res.items():
        if key == "machine" or not isinstance(r, dict):
            continue
        if key.startswith(("montecarlo_", "sweep_")):
            cpu = r.get("cpu_s")
            cpu = cpu["median"] if isinstance(cpu, dict) else cpu
            rows.append(f"| {key} | {r['flexjoint_s']:.2f} | {r.get('peak_memory_mb', 0):.0f} "
                        f"| CPU {cpu if cpu is None else round(cpu, 2)} s, load "
                        f"{r.get('load_before')} |")
        elif key == "per_run_us":
            rows.append(f"| µs per run, 1 thread (fixed / finite) | | | "
                        f"{r['fixed_time']:.0f} / {r['finite_time']:.0f} (load "
                        f"{r.get('load_before')}) |")
        elif key == "study_diy_10000":
            rows.append(f"| DIY Pool(2)+LSODA vs flexjoint, 10^4 (fixed-time) | "
                        f"{r['flexjoint_s']:.2f} vs {r['diy_s_estimated']:.0f} | | "
                        f"ratio {r['ratio_diy']:.1f}x (target 50x) |")
        elif key.startswith("dask_") and "scaling" in r:
            for row in r["scaling"]:
                rows.append(f"| dask {row['workers']} worker(s), {r['samples']} samples | "
                            f"{row['flexjoint_s']:.2f} | {row['peak_memory_mb_client']:.0f} "
                            f"(client) | {row['ratio_local']:.2f}x local ({r['local_s']:.2f} s)"
                            f" |")
        elif key == "study_kernels_per_run":
            rows.append(f"| study kernels, ms per run on 1 thread | | | fixed-time DOP853 "
                        f"{r['fixed_time_dop853_ms']:.2f}, finite-time RK4 "
                        f"{r['finite_time_rk4_ms']:.2f}, fixed-time RK4 "
                        f"{r['fixed_time_rk4_ms']:.2f} (load {r.get('load_before')}) |")
        elif key == "dask_killed_worker":
            rows.append(f"| dask, a worker killed mid-run | {r['wall_s']:.1f} | | "
                        f"{'identical result (test passed)' if r['passed'] else 'FAILED'} |")
    return "\n".join(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="1000,10000,100000",
                    help="Monte Carlo sample counts (1000 is timed after a warm-up run)")
    ap.add_argument("--sweep-sizes", default="1000,10000", help="sweep run counts")
    ap.add_argument("--dask-samples", type=int, default=None,
                    help="samples of the Dask 2-worker vs local case (default: the largest "
                         "of --sizes)")
    ap.add_argument("--scaling-samples", type=int, default=None,
                    help="samples of the 1 -> 2 worker table (default: --dask-samples)")
    ap.add_argument("--local-s", type=float, default=None,
                    help="wall time of the local run of --dask-samples measured earlier "
                         "(with --skip montecarlo)")
    ap.add_argument("--diy-subset", type=int, default=20, help="samples timed for the DIY")
    ap.add_argument("--diy-fj-samples", type=int, default=10_000,
                    help="samples of the flexjoint side of the DIY comparison")
    ap.add_argument("--skip", action="append", default=[],
                    choices=("kernels", "per_run", "montecarlo", "sweep", "dask", "killed",
                             "diy"),
                    help="skip a case")
    ap.add_argument("--json", default=None, metavar="FILE", help="write the results here")
    args = ap.parse_args(argv)
    sizes = [int(x) for x in args.sizes.split(",") if x.strip()]
    sweep_sizes = [int(x) for x in args.sweep_sizes.split(",") if x.strip()]
    res: dict = {"machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                             "platform": platform.platform()}}

    def record(key, fn):
        before = load()
        t = time.perf_counter()
        res[key] = fn()
        res[key]["load_before"] = before
        res[key]["load_after"] = load()
        res[key]["case_wall_s"] = time.perf_counter() - t
        print(f"{key}: " + json.dumps({k: v for k, v in res[key].items() if k != "scaling"}),
              flush=True)
        if args.json:
            Path(args.json).write_text(json.dumps(res, indent=2) + "\n")

    if "kernels" not in args.skip:
        record("study_kernels_per_run", case_kernels)
    if "per_run" not in args.skip:
        record("per_run_us", case_per_run)
    local = {}
    if "montecarlo" not in args.skip:
        for n in sizes:
            fn = case_montecarlo_1000 if n == 1000 else (lambda n=n: case_montecarlo_large(n))
            record(f"montecarlo_{n}", fn)
            local[n] = res[f"montecarlo_{n}"]["flexjoint_s"]
            if n == 1000:
                record("montecarlo_out_1000", case_montecarlo_out_1000)
    if "sweep" not in args.skip:
        for n in sweep_sizes:
            record(f"sweep_{n}", lambda n=n: case_sweep(n))
    n_dask = args.dask_samples or max(sizes)
    if args.local_s is not None:
        local[n_dask] = args.local_s
    n_scale = args.scaling_samples or n_dask
    if "dask" not in args.skip:
        if n_scale != n_dask:
            record(f"dask_scaling_{n_scale}", lambda: case_dask(n_scale, local.get(n_scale)))
        key = "dask_100000" if n_dask == 100_000 else f"dask_{n_dask}"
        record(key, lambda: case_dask(n_dask, local.get(n_dask),
                                      (1, 2) if n_scale == n_dask else (2,)))
    if "killed" not in args.skip:
        record("dask_killed_worker", case_killed_worker)
    if "diy" not in args.skip:
        record("study_diy_10000", lambda: case_diy(args.diy_subset, args.diy_fj_samples))
    print(table(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
