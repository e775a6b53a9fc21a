"""Per-run cost of the lockstep-lanes reduce kernel against the scalar paths.

``python benchmarks/lanes.py [--samples B] [--rounds R] [--lanes 1,4,8,16,32,64]
[--threads 1,2] [--json FILE]`` runs the default Monte Carlo problem (paper plant ±20 %, the
default disturbances, 6 s; ``studies/montecarlo.py``: ``default_reference``,
``default_controllers``, ``sample_inputs``) with the default controller model (2 kHz, zero-order
hold, 1 RK4 substep) through

* ``lanes W``: :func:`flexjoint._compiled.lanes.make_study_zoh_batch_lanes` at ``W`` lanes
  (metrics in the kernel);
* ``zoh scalar``: ``closed_loop.rk4_zoh_batch`` (one run per prange iteration, full histories
  at the samples) + the numpy reduction of the metrics;
* ``rk4 1e-3`` / ``rk4 5e-4``: ``study_kernels.study_rk4_batch`` (continuous loop, law at
  every RK4 stage, metrics in the kernel) for reference;

and prints µs per run (min and median over the rounds, warm, the cases interleaved) for both
laws at each thread count. Then the split of the shipped width's run into its parts, measured
on the same kernel: the plant (``substeps = 3`` minus ``1``, per substep), the comb
disturbance (16 noise components minus none) and the rest (law, checks, metrics), as ns per
law evaluation per lane (one law evaluation per sample: ``n_samples + 1`` per run).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings

import numpy as np

warnings.simplefilter("ignore")

TS = 5e-4
T_END = 6.0


# the Monte Carlo samples packed into the kernels' arrays and their direct-sine rows: the
# helpers of the lanes tests (tests/_helpers.py), not a second copy
sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parents[1] / "tests"))
from _helpers import direct_rows, study_problem  # noqa: E402


def problem(B: int, law: str, seed: int = 2024):
    p = study_problem(B, law, seed, T_END)
    p["direct"] = direct_rows(p["dists"])
    return p


def run_lanes(kernel, p, substeps=1):
    B = p["plants"].shape[0]
    n_samples = int(round(T_END / TS))
    out = np.empty((B, 6))
    st = np.zeros(B, np.int64)
    kernel(p["plants"], p["refc"], p["refs"], p["gains"], p["dists"], p["step_times"], p["y0"],
           0.0, TS, substeps, n_samples, p["t_f"], p["tol"], 1e6, out, st, np.zeros(B),
           np.zeros(B, np.int64))
    return out, st


def run_zoh_scalar(p):
    from flexjoint._compiled import closed_loop as K

    B = p["plants"].shape[0]
    n = int(round(T_END / TS))
    keep = np.arange(n + 1, dtype=np.int64)
    out_y = np.empty((B, n + 1, 5))
    out_aux = np.empty((B, n + 1, 4))
    st = np.zeros(B, np.int64)
    refcs = np.ascontiguousarray(np.broadcast_to(p["refc"], (B, *p["refc"].shape)))
    K.rk4_zoh_batch(p["plants"], refcs, np.ascontiguousarray(np.broadcast_to(p["refs"], (B, 5))),
                    np.ascontiguousarray(np.broadcast_to(p["gains"], (B, 9))), p["direct"],
                    p["step_times"], p["y0"], 0.0, TS, n, keep, 1e6, out_y, out_aux, st,
                    np.zeros(B), np.zeros(B, np.int64), np.zeros(B, np.int64), 1)
    t = TS * keep
    after = t >= p["t_f"]
    E = out_y[:, :, 0] - out_y[:, :, 2]
    tau = out_aux[:, :, 0]
    a = np.abs(out_aux[:, :, 2])
    resid = (E[:, after].max(axis=1) - E[:, after].min(axis=1)) / 2
    above = a >= p["tol"]
    j = np.where(above.any(axis=1), n - np.argmax(above[:, ::-1], axis=1), -1)
    conv = np.where(j == n, np.nan, t[np.minimum(j + 1, n)])
    peak = np.abs(tau).max(axis=1)
    emax = a.max(axis=1)
    iae = TS * (a.sum(axis=1) - (a[:, 0] + a[:, -1]) / 2)
    d = np.diff(tau, axis=1)[:, after[:-1]]
    chat = np.sqrt((d * d).mean(axis=1))
    return np.stack([resid, conv, peak, emax, iae, chat], axis=1), st


def run_rk4(p, dt):
    from flexjoint._compiled import study_kernels as sk

    B = p["plants"].shape[0]
    n = int(round(T_END / dt))
    out = np.empty((B, sk.N_METRICS))
    st = np.zeros(B, np.int64)
    sk.study_rk4_batch(p["plants"], p["refc"], p["refs"], p["gains"], p["dists"],
                       p["step_times"], p["y0"], 0.0, dt, n, p["t_f"], p["tol"], 1e6, out, st,
                       np.zeros(B), np.zeros(B, np.int64))
    return out, st


def timed_interleaved(cases, rounds):
    """``{name: (wall min, wall median, CPU min)}`` [s] of warm calls, the cases interleaved
    round by round (a shared machine's load then weighs on every case alike). CPU is this
    process's time, all threads; with one thread it is the steadier figure."""
    for _, fn in cases:
        fn()                                   # warm (compile / cache load)
    wall = {name: [] for name, _ in cases}
    cpu = {name: [] for name, _ in cases}
    for _ in range(rounds):
        for name, fn in cases:
            c = time.process_time()
            t = time.perf_counter()
            fn()
            wall[name].append(time.perf_counter() - t)
            cpu[name].append(time.process_time() - c)
    return {name: (min(wall[name]), float(np.median(wall[name])), min(cpu[name]))
            for name, _ in cases}


def main(argv=None) -> int:
    import numba

    from flexjoint._compiled import lanes as L

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=128)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--lanes", default="1,4,8,16,32,64")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    widths = [int(w) for w in a.lanes.split(",")]
    threads = [int(n) for n in a.threads.split(",")]
    B = a.samples
    kernels = {w: (L.study_zoh_batch_lanes if w == L.LANES else
                   L.make_study_zoh_batch_lanes(w)[0]) for w in widths}
    laws = ("fixed-time", "finite-time")
    probs = {law: problem(B, law) for law in laws}
    n_law = int(round(T_END / TS)) + 1
    rows = []
    old = numba.get_num_threads()
    try:
        for nt in threads:
            numba.set_num_threads(min(nt, numba.config.NUMBA_NUM_THREADS))
            for law in laws:
                p = probs[law]
                cases = [(f"lanes {w}", lambda w=w, p=p: run_lanes(kernels[w], p))
                         for w in widths]
                cases += [("zoh scalar", lambda p=p: run_zoh_scalar(p)),
                          ("rk4 1e-3", lambda p=p: run_rk4(p, 1e-3)),
                          ("rk4 5e-4", lambda p=p: run_rk4(p, 5e-4))]
                res = timed_interleaved(cases, a.rounds)
                for name, _ in cases:
                    tmin, tmed, cmin = res[name]
                    rows.append({"threads": nt, "law": law, "path": name,
                                 "us_per_run_min": 1e6 * tmin / B,
                                 "us_per_run_median": 1e6 * tmed / B,
                                 "cpu_us_per_run_min": 1e6 * cmin / B})
                    print(f"{nt} thr  {law:11s}  {name:11s}  wall {1e6 * tmin / B:9.1f} µs/run "
                          f"min {1e6 * tmed / B:9.1f} median   CPU {1e6 * cmin / B:9.1f} µs/run",
                          flush=True)
        # where the time of the shipped kernel goes (one thread)
        numba.set_num_threads(1)
        w = L.LANES if L.LANES in widths else max(widths)
        split = {}
        for law in laws:
            p = probs[law]
            # the same runs without the comb (rows cut to their head, m = 0)
            p0 = dict(p, dists=np.ascontiguousarray(
                np.concatenate([p["dists"][:, :8], np.zeros((B, 1))], axis=1)))
            res = timed_interleaved(
                [("1", lambda p=p: run_lanes(kernels[w], p, 1)),
                 ("3", lambda p=p: run_lanes(kernels[w], p, 3)),
                 ("no comb", lambda p0=p0: run_lanes(kernels[w], p0, 1))], a.rounds)
            t1, t3, tn = (res[k][2] for k in ("1", "3", "no comb"))
            per = 1e9 / (B * n_law)               # s -> ns per law evaluation per lane
            plant = (t3 - t1) / 2 * per
            comb = (t1 - tn) * per
            split[law] = {"total_ns": t1 * per, "plant_substep_ns": plant, "comb_ns": comb,
                          "law_checks_metrics_ns": t1 * per - plant - comb}
            print(f"split {law:11s} lanes {w}, 1 thread, CPU: {t1 * per:6.2f} ns per law evaluation"
                  f" = plant substep {plant:5.2f} + comb {comb:5.2f} + law/checks/metrics "
                  f"{t1 * per - plant - comb:5.2f}", flush=True)
    finally:
        numba.set_num_threads(old)
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"samples": B, "t_end_s": T_END, "sample_time_s": TS, "rows": rows,
                       "split": split, "law_evaluations_per_run": n_law}, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
