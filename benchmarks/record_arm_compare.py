"""Re-record the shipped arm comparisons (``src/flexjoint/data/arm_compare_*.json``).

These runs take tens of minutes (UR5: every simulation is a pinocchio chain), so the package
ships their results and ``flexjoint reproduce`` shows them next to a live re-run of the fast
planners. Usage::

    python benchmarks/record_arm_compare.py ur5 OUT.json
    python benchmarks/record_arm_compare.py planar2-pd-feedforward OUT.json

Each file records the exact call in ``recorded_with``.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np

from flexjoint.experiments.arm_compare import compare_planners, finite_or_none
from flexjoint.models.arm import ElasticJointArm
from flexjoint.optimize.arm_planners import PLANNERS, minimum_duration
from flexjoint.optimize.arm_problem import ArmMove

UR5_PSO = {"hotp-pso": {"iterations": 20, "n_particles": 16, "polish_nfev": 60},
           "robust-minmax": {"iterations": 8, "n_particles": 12, "polish_nfev": 30}}
UR5_PSO_MIN = {"n_particles": 8, "iterations": 6, "polish_nfev": 20}
#: per joint holding torque + 90 % of the quintic's dynamic margin at 1.5 s on joints 1-3
#: (the issue's 90 % of the quintic's peak is below the holding torque of joints 2 and 3),
#: the rated 28 N·m on the still wrist joints
UR5_LIMIT = [1.955, 35.26, 14.88, 28.0, 28.0, 28.0]


def record_ur5(out: str) -> None:
    arm = ElasticJointArm.from_robot("ur5")
    move = ArmMove(arm, np.radians([0, -90, 90, -90, -90, 0]),
                   np.radians([30, -60, 60, -90, -90, 0]), t_f=1.5,
                   controller="pd-feedforward")
    t0 = time.perf_counter()
    res = compare_planners(move, open_loop=True, sensitivity_scales=(0.8, 0.9, 1.0, 1.1, 1.2),
                           planner_options=UR5_PSO,
                           progress=lambda s: print("planner", s, flush=True))
    mins = {}
    for name in PLANNERS:
        print("minimum duration", name, flush=True)
        opts = {"seed": 0, **UR5_PSO_MIN} if name in ("hotp-pso", "robust-minmax") else {}
        mins[name] = minimum_duration(name, move, torque_limit=UR5_LIMIT,
                                      planner_options=opts).to_dict()
    res["minimum_duration"] = mins
    res["minimum_duration_note"] = ("hotp-pso / robust-minmax minimum durations with smaller "
                                    "budgets (n_particles 8, iterations 6, polish_nfev 20)")
    res["planner_options"] = UR5_PSO
    res["recorded_with"] = (
        "benchmarks/record_arm_compare.py ur5: compare_planners(ArmMove(ur5, "
        "(0,-90,90,-90,-90,0) deg -> (30,-60,60,-90,-90,0) deg, t_f=1.5, "
        "controller='pd-feedforward'), open_loop=True, sensitivity_scales=(0.8, 0.9, 1.0, 1.1, "
        f"1.2), planner_options={UR5_PSO}); minimum durations by minimum_duration(name, move, "
        f"torque_limit={UR5_LIMIT}) = per joint holding torque + 90 % of the quintic's dynamic "
        "margin at 1.5 s on joints 1-3 (the issue's 90 % of the quintic's peak is below the "
        "holding torque of joints 2 and 3: infeasible for every planner), the rated 28 N m on "
        "the still wrist joints")
    res["wall_s"] = time.perf_counter() - t0
    with open(out, "w") as fh:
        json.dump(finite_or_none(res), fh, indent=1, sort_keys=True)


if __name__ == "__main__":
    which, out = sys.argv[1], sys.argv[2]
    {"ur5": record_ur5}[which](out)
