"""Multi-link arm benchmark (issue 11): planar2 and ur5, flexjoint vs the ways a user would do it.

Usage::

    python benchmarks/arm.py [--json out.json] [--duration 5] [--repeats 3] [--skip-ur5]

``arm_planar2``: fixed-time NTSMC per joint tracking the exact (flatness) motor reference of
a degree-9 link plan (0°, 0°) -> (60°, −30°) in 2 s, 5 s simulated, plant started 3° off the
reference. Tight reference: scipy DOP853 rtol = atol = 1e-13 on the numpy plant
(:class:`flexjoint.models.arm.ElasticJointArm`) with the numpy per-joint law.

* ``flexjoint_s``: the compiled planar2 kernel (:func:`flexjoint._compiled.arm.run_planar2`,
  DOP853 rtol = atol = 1e-10), warm (compile time excluded, reported separately);
* ``mujoco_s``: MuJoCo model of the same arm (:mod:`flexjoint.models.mujoco_model`), RK4,
  the controller called from Python every step (torque held over the step), ``dt = 1e-4`` s;
* ``diy_s``: pinocchio ``aba`` on the planar2 URDF + scipy ``solve_ivp`` DOP853
  (rtol = atol = 1e-10) with the numpy law called in the right-hand side.

``max_abs_error_rad`` is flexjoint's max |e1 − e1_ref| over the output grid (and the peers'
errors are reported too: MuJoCo's held torque makes its error O(dt)). The motor error of the
NTSMC loop is nearly independent of the link states (φ cancels the spring torque), so the
``*link_max_abs_error_rad`` keys (max |q − q_ref|) are the more telling accuracy figures.

``arm_ur5``: same set-up on the 6-joint UR5 URDF (3-joint move, the wrist held), 1 s
simulated (``--ur5-duration``), static (eq. 18) motor reference, rtol = atol = 1e-8 against a
1e-11 scipy reference on the numpy plant: ``flexjoint_s`` = the compiled URDF-chain kernel
(:func:`flexjoint._compiled.arm.run_arm`, numba RNEA/CRBA of the same pinocchio model),
``diy_s`` = pinocchio ``aba`` + the Spong equations + scipy DOP853 written by hand.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
import warnings

import numpy as np
from scipy.integrate import solve_ivp

import flexjoint as fj
from flexjoint.models.arm import ElasticJointArm, robot_data_dir
from flexjoint.trajectories.arm_feedforward import ArmMotorReference
from flexjoint.trajectories.joint_space import joint_plan


def _law(ctrl, e1, e2, phi):
    """The controller's law applied elementwise: u for the errors and φ of each joint."""
    return ctrl.law(0.0, e1, e2, phi, np.zeros((*np.shape(e1), 0)))[0]


def _numpy_rhs(arm, ref, ctrl):
    n = arm.n_joints

    def rhs(t, x):
        th = ref.evaluate(np.array(t), 2)
        e1 = th[0] - x[2 * n:3 * n]
        e2 = th[1] - x[3 * n:]
        u = _law(ctrl, e1, e2, th[2] + arm.motor_drift(x))
        return arm.dynamics(t, x, -arm.B * u)

    return rhs


def _log(msg: str) -> None:
    print(f"[arm bench] {msg}", file=sys.stderr, flush=True)


def _median_time(fn, repeats):
    times = []
    out = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def bench_planar2(duration: float, repeats: int) -> dict:
    import mujoco
    import pinocchio as pin

    from flexjoint._compiled.arm import run_planar2
    from flexjoint.models.mujoco_model import build_mujoco_model

    arm = ElasticJointArm.from_robot("planar2")
    plan = joint_plan("flat9", np.radians([0.0, 0.0]), np.radians([60.0, -30.0]), 2.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ctrl = fj.FixedTimeNTSMC()
    ref = ArmMotorReference(arm, plan, "exact")
    x0 = arm.rest_state(np.radians([3.0, -3.0]))
    t_out = np.linspace(0.0, duration, 501)

    def e1_of(t, y):
        th = ref.evaluate(t, 0)[0]
        return th - y[:, 4:6]

    t0 = time.perf_counter()
    tight = solve_ivp(_numpy_rhs(arm, ref, ctrl), (0, duration), x0, method="DOP853",
                      rtol=1e-13, atol=1e-13, t_eval=t_out)
    ref_s = time.perf_counter() - t0
    e1_ref = e1_of(t_out, tight.y.T)
    _log(f"planar2 tight reference: {ref_s:.1f} s ({tight.nfev} evaluations)")

    t0 = time.perf_counter()
    run_planar2(arm, plan, ctrl, mode="exact", t_end=duration, x0=x0, t_eval=t_out)
    compile_s = time.perf_counter() - t0
    fj_s, r = _median_time(lambda: run_planar2(arm, plan, ctrl, mode="exact", t_end=duration,
                                               x0=x0, t_eval=t_out, rtol=1e-10, atol=1e-10),
                           repeats)
    fj_err = float(np.abs(r["aux"][:, 4:6] - e1_ref).max())
    fj_link_err = float(np.abs(r["y"][:, :2] - tight.y.T[:, :2]).max())
    _log(f"planar2 flexjoint: {fj_s:.4f} s, error {fj_err:.2e} rad (compile {compile_s:.1f} s)")

    # MuJoCo with the controller in Python every step
    mj = build_mujoco_model(arm, timestep=1e-4)
    dt = 1e-4
    n_steps = int(round(duration / dt))
    keep = set(np.rint(t_out / dt).astype(int).tolist())

    def run_mujoco():
        mj.set_state(x0)
        d = mj.data
        mujoco.mj_forward(mj.model, d)
        ys = []
        for k in range(n_steps + 1):
            x = mj.state()
            if k in keep:
                ys.append(x)
            if k == n_steps:
                break
            th = ref.evaluate(np.array(k * dt), 2)
            u = _law(ctrl, th[0] - x[4:6], th[1] - x[6:8], th[2] + arm.motor_drift(x))
            d.qfrc_applied[mj.rotor_dof] = -arm.B * u
            mujoco.mj_step(mj.model, d)
        return np.array(ys)

    mj_s, ym = _median_time(run_mujoco, 1)
    mj_err = float(np.abs(e1_of(t_out, ym) - e1_ref).max())
    _log(f"planar2 mujoco: {mj_s:.2f} s, error {mj_err:.2e} rad")

    # DIY: pinocchio aba + scipy
    model = pin.buildModelFromUrdf(str(robot_data_dir() / "planar2.urdf"))
    data = model.createData()
    K, B = arm.K, arm.B

    def diy_rhs(t, x):
        q, v, th_, thd = x[0:2], x[2:4], x[4:6], x[6:8]
        r_ = ref.evaluate(np.array(t), 2)
        phi = r_[2] + K * (th_ - q) / B
        u = _law(ctrl, r_[0] - th_, r_[1] - thd, phi)
        tau = -B * u
        spring = K * (th_ - q)
        qdd = pin.aba(model, data, q, v, spring)
        return np.concatenate([v, qdd, thd, (tau - spring) / B])

    diy_s, sol = _median_time(lambda: solve_ivp(diy_rhs, (0, duration), x0, method="DOP853",
                                                rtol=1e-10, atol=1e-10, t_eval=t_out), 1)
    diy_err = float(np.abs(e1_of(t_out, sol.y.T) - e1_ref).max())
    _log(f"planar2 diy: {diy_s:.2f} s, error {diy_err:.2e} rad")
    return {
        "flexjoint_s": fj_s, "mujoco_s": mj_s, "diy_s": diy_s,
        "ratio_mujoco": mj_s / fj_s, "ratio_diy": diy_s / fj_s,
        "max_abs_error_rad": fj_err, "mujoco_max_abs_error_rad": mj_err,
        "diy_max_abs_error_rad": diy_err, "compile_s": compile_s, "reference_s": ref_s,
        "link_max_abs_error_rad": fj_link_err,
        "mujoco_link_max_abs_error_rad": float(np.abs(ym[:, :2] - tight.y.T[:, :2]).max()),
        "diy_link_max_abs_error_rad": float(np.abs(sol.y.T[:, :2] - tight.y.T[:, :2]).max()),
        "duration_s": duration, "flexjoint_n_rhs": r["n_rhs"],
    }


def bench_ur5(duration: float) -> dict:
    import pinocchio as pin

    arm = ElasticJointArm.from_robot("ur5")
    n = arm.n_joints
    start = np.radians([0.0, -90.0, 90.0, 0.0, 0.0, 0.0])
    goal = start + np.radians([30.0, -20.0, 20.0, 0.0, 0.0, 0.0])
    plan = joint_plan("flat9", start, goal, 1.5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ctrl = fj.FixedTimeNTSMC()
    ref = ArmMotorReference(arm, plan, "static")
    x0 = arm.rest_state(start + np.radians(1.0))
    t_out = np.linspace(0.0, duration, 201)
    tol = dict(method="DOP853", rtol=1e-8, atol=1e-8, t_eval=t_out)
    t0 = time.perf_counter()
    tight = solve_ivp(_numpy_rhs(arm, ref, ctrl), (0, duration), x0, method="DOP853",
                      rtol=1e-11, atol=1e-11, t_eval=t_out)
    ref_s = time.perf_counter() - t0
    _log(f"ur5 tight reference: {ref_s:.1f} s ({tight.nfev} evaluations)")
    from flexjoint._compiled.arm import run_arm

    def run_fj():
        return run_arm(arm, plan, ctrl, mode="static", t_end=duration, x0=x0, t_eval=t_out,
                       rtol=1e-8, atol=1e-8)

    t0 = time.perf_counter()
    run_fj()
    compile_s = time.perf_counter() - t0
    fj_s, r = _median_time(run_fj, 3)
    _log(f"ur5 flexjoint: {fj_s:.3f} s (compile {compile_s:.1f} s)")
    model = pin.buildModelFromUrdf(str(robot_data_dir() / "ur5.urdf"))
    data = model.createData()
    K, B = arm.K, arm.B

    def diy_rhs(t, x):
        q, v, th_, thd = x[0:n], x[n:2 * n], x[2 * n:3 * n], x[3 * n:]
        r_ = ref.evaluate(np.array(t), 2)
        u = _law(ctrl, r_[0] - th_, r_[1] - thd, r_[2] + K * (th_ - q) / B)
        spring = K * (th_ - q)
        qdd = pin.aba(model, data, q, v, spring)
        return np.concatenate([v, qdd, thd, (-B * u - spring) / B])

    diy_s, sol2 = _median_time(lambda: solve_ivp(diy_rhs, (0, duration), x0, **tol), 1)
    _log(f"ur5 diy: {diy_s:.2f} s")
    y = r["y"][:, :4 * n].T
    return {"flexjoint_s": fj_s, "diy_s": diy_s, "ratio_diy": diy_s / fj_s,
            "max_abs_error_rad": float(np.abs(y - tight.y)[2 * n:3 * n].max()),
            "diy_max_abs_error_rad": float(np.abs(sol2.y - tight.y)[2 * n:3 * n].max()),
            "link_max_abs_error_rad": float(np.abs(y - tight.y)[:n].max()),
            "diy_link_max_abs_error_rad": float(np.abs(sol2.y - tight.y)[:n].max()),
            "compile_s": compile_s, "reference_s": ref_s, "duration_s": duration}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", default=None, help="write the results to this JSON file")
    p.add_argument("--duration", type=float, default=5.0)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--skip-ur5", action="store_true")
    p.add_argument("--skip-planar2", action="store_true")
    p.add_argument("--ur5-duration", type=float, default=1.0)
    args = p.parse_args(argv)
    out = {} if args.skip_planar2 else {"arm_planar2": bench_planar2(args.duration,
                                                                     args.repeats)}
    if not args.skip_ur5:
        out["arm_ur5"] = bench_ur5(args.ur5_duration)
    for case, res in out.items():
        print(f"{case}:")
        for key, val in res.items():
            print(f"  {key:28s} {val:.4g}" if isinstance(val, float) else f"  {key:28s} {val}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(out, fh, indent=2, sort_keys=True)
    print(json.dumps({k: {kk: (vv if not isinstance(vv, float) or math.isfinite(vv) else None)
                          for kk, vv in v.items()} for k, v in out.items()}, sort_keys=True))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
