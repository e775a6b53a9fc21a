"""Re-record the shipped arm comparisons (``src/flexjoint/data/arm_compare_*.json``).

These runs take tens of minutes (UR5: every simulation is a pinocchio chain), so the package
ships their results and ``flexjoint reproduce`` shows them next to a live re-run of the fast
planners. Usage::

    python benchmarks/record_arm_compare.py ur5-compare /tmp/c.json     # ~1 h
    python benchmarks/record_arm_compare.py ur5-min-pso /tmp/m.json     # side by side
    python benchmarks/record_arm_compare.py ur5-merge /tmp/c.json /tmp/m.json \
        src/flexjoint/data/arm_compare_ur5.json

The planar2 comparisons are recorded with the CLI (their ``recorded_with``), e.g.
``flexjoint arm compare --robot planar2 --goal 60 -30 --controller pd-feedforward --out DIR
--json --min-duration``.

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
#: smaller budgets for the minimum durations (the PSO planners re-plan at every candidate
#: duration); their own simulated check is skipped (``verify=False``): minimum_duration
#: simulates every candidate itself (residual and torque), and the PSO planners' check adds
#: an ideal-motor scipy run per band corner (~25 s each on UR5)
UR5_PSO_MIN = {"n_particles": 8, "iterations": 6, "polish_nfev": 20, "verify": False}
#: planners whose open-loop replay is run on UR5: the polynomial plans (a shaped plan's
#: replay evaluates its 27-impulse reference and the inverse dynamics in every right-hand
#: side of scipy's DOP853 and took > 20 min a case)
UR5_OPEN_LOOP = ("quintic", "hotp-pso", "flatness", "robust-minmax")
#: per joint holding torque + 90 % of the quintic's dynamic margin at 1.5 s on joints 1-3
#: (the issue's 90 % of the quintic's peak is below the holding torque of joints 2 and 3),
#: the rated 28 N·m on the still wrist joints
UR5_LIMIT = [1.955, 35.26, 14.88, 28.0, 28.0, 28.0]


def _ur5_move():
    arm = ElasticJointArm.from_robot("ur5")
    return ArmMove(arm, np.radians([0, -90, 90, -90, -90, 0]),
                   np.radians([30, -60, 60, -90, -90, 0]), t_f=1.5,
                   controller="pd-feedforward")


def _dump(obj, out: str) -> None:
    with open(out, "w") as fh:
        json.dump(finite_or_none(obj), fh, indent=1, sort_keys=True)


def ur5_compare(out: str) -> None:
    """Every planner, closed and open loop, the sensitivity curve, the MuJoCo replay."""
    t0 = time.perf_counter()
    res = compare_planners(_ur5_move(), open_loop=UR5_OPEN_LOOP,
                           sensitivity_scales=(0.8, 0.9, 1.0, 1.1, 1.2),
                           planner_options=UR5_PSO,
                           progress=lambda s: print("planner", s, flush=True))
    res["wall_s"] = time.perf_counter() - t0
    _dump(res, out)


def ur5_minimum_durations(out: str) -> None:
    """The shortest duration of every planner under :data:`UR5_LIMIT`."""
    t0 = time.perf_counter()
    move = _ur5_move()
    mins = {}
    for name in PLANNERS:
        print("minimum duration", name, flush=True)
        opts = {"seed": 0, **UR5_PSO_MIN} if name in ("hotp-pso", "robust-minmax") else {}
        mins[name] = minimum_duration(name, move, torque_limit=UR5_LIMIT,
                                      planner_options=opts).to_dict()
    _dump({"minimum_duration": mins, "wall_s": time.perf_counter() - t0}, out)


#: the PSO planners' minimum-duration search on UR5 (each candidate re-plans: ~5 min a
#: candidate for robust-minmax at the budgets above on a loaded 2-core machine)
UR5_PSO_MIN_FAST = {"n_particles": 8, "iterations": 4, "polish_nfev": 10, "verify": False}
UR5_PSO_MIN_RANGE = {"t_min": 1.0, "t_max": 3.0, "n_grid": 6, "rel_tol": 0.02}


def ur5_minimum_durations_pso(out: str) -> None:
    """The PSO planners' shortest durations with :data:`UR5_PSO_MIN_FAST` over
    :data:`UR5_PSO_MIN_RANGE`; the others' are carried over from the shipped file (their
    planners and the simulation are unchanged). Written after each planner."""
    import importlib.resources as ir

    t0 = time.perf_counter()
    shipped = json.loads((ir.files("flexjoint") / "data" / "arm_compare_ur5.json")
                         .read_text(encoding="utf-8"))
    mins = {k: v for k, v in shipped["minimum_duration"].items()
            if k not in ("hotp-pso", "robust-minmax")}
    move = _ur5_move()
    for name in ("hotp-pso", "robust-minmax"):
        print("minimum duration", name, flush=True)
        mins[name] = minimum_duration(name, move, torque_limit=UR5_LIMIT,
                                      planner_options={"seed": 0, **UR5_PSO_MIN_FAST},
                                      **UR5_PSO_MIN_RANGE).to_dict()
        _dump({"minimum_duration": mins, "wall_s": time.perf_counter() - t0}, out)


def ur5_merge(compare_json: str, minimum_json: str, out: str) -> None:
    """One file of the two runs (they are independent, so they can run side by side)."""
    with open(compare_json) as fh:
        res = json.load(fh)
    with open(minimum_json) as fh:
        mins = json.load(fh)
    res["minimum_duration"] = mins["minimum_duration"]
    for name in PLANNERS:          # a search cut short (ur5-min-pso writes after each planner)
        res["minimum_duration"].setdefault(name, {
            "planner": name, "success": False, "not_run": True, "duration_s": None,
            "message": f"{name}: the minimum-duration search was not finished (it re-plans "
                       "at every candidate duration)"})
    res["minimum_duration_note"] = (
        f"hotp-pso / robust-minmax minimum durations with smaller budgets {UR5_PSO_MIN_FAST} "
        f"over {UR5_PSO_MIN_RANGE} (verify=False: minimum_duration simulates each candidate); "
        "the other planners' minimum durations are carried over from the session-4 recording "
        "(same planners, same simulation)")
    res["planner_options"] = UR5_PSO
    res["recorded_with"] = (
        "benchmarks/record_arm_compare.py (ur5-compare, ur5-min-pso, ur5-merge): "
        "compare_planners(ArmMove(ur5, (0,-90,90,-90,-90,0) deg -> (30,-60,60,-90,-90,0) deg, "
        f"t_f=1.5, controller='pd-feedforward'), open_loop={UR5_OPEN_LOOP}, "
        "sensitivity_scales=(0.8, 0.9, "
        f"1.0, 1.1, 1.2), planner_options={UR5_PSO}); minimum durations by "
        f"minimum_duration(name, move, torque_limit={UR5_LIMIT}) = per joint holding torque + "
        "90 % of the quintic's dynamic margin at 1.5 s on joints 1-3 (the issue's 90 % of the "
        "quintic's peak is below the holding torque of joints 2 and 3: infeasible for every "
        "planner), the rated 28 N m on the still wrist joints")
    res["wall_s"] = float(res["wall_s"]) + float(mins["wall_s"])
    _dump(res, out)


if __name__ == "__main__":
    steps = {"ur5-compare": ur5_compare, "ur5-min": ur5_minimum_durations,
             "ur5-min-pso": ur5_minimum_durations_pso,
             "ur5-merge": ur5_merge}
    if len(sys.argv) < 3 or sys.argv[1] not in steps:
        sys.exit("usage: record_arm_compare.py {ur5-compare OUT | ur5-min OUT | ur5-min-pso OUT | "
                 "ur5-merge COMPARE MIN OUT}")
    steps[sys.argv[1]](*sys.argv[2:])
