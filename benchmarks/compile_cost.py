"""Compile cost of the default paths: CPU seconds and numba specialisations per scenario.

Each scenario runs in a fresh subprocess; ``--cache DIR`` sets ``NUMBA_CACHE_DIR`` (a new
empty folder measures a cold machine, the same folder again a warm one). Prints one JSON
line per scenario: ``{"scenario", "cpu_s", "wall_s", "specialisations", "dispatchers"}``
where ``specialisations`` is ``sum(len(d.signatures))`` over the numba dispatchers of
``flexjoint._compiled.*`` after the scenario (cold: every specialisation compiled; warm:
only the entry kernels loaded from the cache).

    python benchmarks/compile_cost.py --cache /tmp/nc-cold simulate_fixed track ...
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

#: scenario -> python code run in the child (after ``import flexjoint as fj``)
SCENARIOS = {
    "simulate_fixed": "fj.simulate(fj.JointParams.paper(), fj.FixedTimeNTSMC(), "
                      "fj.HOTP(0.0039761, 2.928, 0.1745, 0.7854), (0.0, 6.0))",
    "simulate_finite": "fj.simulate(fj.JointParams.paper(), fj.FiniteTimeNTSMC(), "
                       "fj.HOTP(0.0039761, 2.928, 0.1745, 0.7854), (0.0, 6.0))",
    "track": "cli(['track', '--duration', '4', '--json'])",
    "montecarlo": "cli(['montecarlo', '--samples', '20', '--json'])",
    "montecarlo_1000": "cli(['montecarlo', '--samples', '1000', '--json'])",
    "sweep": "cli(['sweep', '--grid', 'plant.K=100:120:2', '--json'])",
    "arm_track": "cli(['arm', 'track', '--goal', '60', '-30', '--tf', '0.5', '--duration', '1', "
                 "'--json'])",
    "reproduce": "cli(['reproduce', '--out', OUT, '--quiet'])",
}

_CHILD = r"""
import io, json, os, resource, sys, time, contextlib, tempfile
t0 = time.perf_counter()
import flexjoint as fj
from flexjoint.cli import main as _main
OUT = tempfile.mkdtemp(prefix='fj-cc-')
def cli(argv):
    with contextlib.redirect_stdout(io.StringIO()):
        rc = _main(argv)
    assert rc == 0, (argv, rc)
exec(sys.argv[1])
wall = time.perf_counter() - t0
ru = resource.getrusage(resource.RUSAGE_SELF)
ch = resource.getrusage(resource.RUSAGE_CHILDREN)   # reproduce's forked workers
from flexjoint._compiled.cache import dispatchers
counts = {n: len(d.signatures) for n, d in dispatchers().items() if d.signatures}
multi = {n: [str(s) for s in d.signatures] for n, d in dispatchers().items()
         if len(d.signatures) > 1}
print(json.dumps({"cpu_s": ru.ru_utime + ru.ru_stime + ch.ru_utime + ch.ru_stime,
                  "wall_s": wall,
                  "specialisations": sum(counts.values()), "dispatchers": counts,
                  "multiple": multi}))
"""


def run(scenario: str, cache: str, src: str | None = None) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    if src:
        env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", _CHILD, SCENARIOS[scenario]], env=env,
                         capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise SystemExit(f"{scenario} failed:\n{out.stderr[-3000:]}")
    res = json.loads(out.stdout.strip().splitlines()[-1])
    res["scenario"] = scenario
    res["process_wall_s"] = time.perf_counter() - t0
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", default=list(SCENARIOS), choices=list(SCENARIOS))
    ap.add_argument("--cache", help="NUMBA_CACHE_DIR (default: a new empty folder, cold)")
    ap.add_argument("--src", help="prepended to PYTHONPATH (the package's src folder)")
    ap.add_argument("--each-cold", action="store_true",
                    help="every scenario in its own new cache folder (cold), then again warm")
    a = ap.parse_args()
    for sc in a.scenarios:
        cache = a.cache or tempfile.mkdtemp(prefix="numba-cold-")
        r = run(sc, cache, a.src)
        print(json.dumps(r), flush=True)
        if a.each_cold:
            r = run(sc, cache, a.src)
            r["scenario"] += " (warm)"
            print(json.dumps(r), flush=True)


if __name__ == "__main__":
    main()
