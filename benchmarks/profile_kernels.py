"""Where the time of the single fixed-time run goes (see docs/performance.md).

``python benchmarks/profile_kernels.py`` prints, for the ``single_fixed_time`` scenario of
``benchmarks/run.py``: the whole ``flexjoint.simulate`` call, the DOP853 / DOPRI5 kernels called
directly on the packed arrays (so the difference is the Python wrapper), the number of
right-hand-side evaluations, and the cost of one closed-loop right-hand side in a compiled
loop. Minimum and 25th percentile of warm repeats (robust on a shared machine).
"""

from __future__ import annotations

import math
import os
import sys
import time
import warnings

import numpy as np
from numba import njit

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
warnings.simplefilter("ignore")

import run as B  # noqa: E402  (the benchmark's scenario)
from flexjoint._compiled import closed_loop as K  # noqa: E402
from flexjoint.simulation.backends import compiled as fb  # noqa: E402  (the packing)


def _times(fn, n: int) -> tuple[float, float]:
    fn()
    ts = []
    for _ in range(n):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return min(ts), float(np.percentile(ts, 25))


@njit
def _rhs_loop(n, plant, refc, refs, gains, dist, y, dy):
    acc = 0.0
    for k in range(n):
        y[2] = 0.1 + 1e-7 * k
        t = 0.001 * (k % 5000)
        K.closed_loop_rhs(t, y, dy, plant, refc, refs, gains, dist, False)
        acc += dy[3]
    return acc


def main() -> int:
    pk = fb.pack_runs((B.P,), (B.P,), (B.REF,), (B.FIXED_C,), (fb._NO_DISTURBANCE,),
                       np.zeros((1, 4)), 0.0, B.T_END, False)
    br = pk.breaks[0, : pk.n_breaks[0]]
    oy = np.empty((B.T_EVAL.size, 5))
    oa = np.empty((B.T_EVAL.size, 4))
    args = (pk.plants[0], pk.refcs[0], pk.refss[0], pk.gains[0], pk.dists[0],
            pk.step_times[0], pk.y0[0], 0.0, B.T_END, B.T_EVAL, br)

    def dop853():
        return K.dop853_integrate(*args, B.SINGLE_RTOL, B.SINGLE_ATOL, 0.0, math.inf,
                                  1_000_000, 1e6, oy, oa)

    def dopri():
        return K.dopri5_integrate(*args, B.FJ_RTOL, B.FJ_ATOL, 0.0, math.inf, 1_000_000,
                                  1e6, oy, oa)

    for label, whole, kern in (("dop853-compiled", B.fj_fixed, dop853),
                               ("dopri-compiled", B.fj_fixed_dopri, dopri)):
        w = _times(whole, 300)
        k = _times(kern, 300)
        n_rhs = int(kern()[3])
        print(f"{label}: simulate {w[0] * 1e6:.0f}/{w[1] * 1e6:.0f} us, kernel "
              f"{k[0] * 1e6:.0f}/{k[1] * 1e6:.0f} us (min/p25), wrapper "
              f"~{(w[0] - k[0]) * 1e6:.0f} us, {n_rhs} RHS evaluations")
    y = np.array([0.1, 0.2, 0.15, 0.1, 0.0])
    dy = np.empty(5)
    rargs = (pk.plants[0], pk.refcs[0], pk.refss[0], pk.gains[0], pk.dists[0], y, dy)
    _rhs_loop(10, *rargs)
    n = 1_000_000
    best = min(_times(lambda: _rhs_loop(n, *rargs), 5))
    print(f"closed_loop_rhs (fixed-time law, compiled loop): {best / n * 1e9:.0f} ns per call")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
