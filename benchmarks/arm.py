"""Multi-link arm benchmark (issues 11, 25): planar2 and UR5 against MuJoCo and scipy + pinocchio.

Usage::

    python benchmarks/arm.py [--json out.json] [--repeats 3] [--skip-ur5] [--skip-planar2]
                             [--compare [--quick]]

``arm_planar2``: the nominal closed loop of ``flexjoint arm compare --goal 60 -30``: planar2,
the quintic (0°, 0°) -> (60°, −30°) in 1.5 s with its static motor reference, the default
``pd-feedforward`` loop sampled at 2 kHz (zero-order hold), 1.5 s move + 1.5 s settle, from rest
on the reference's start.

* ``flexjoint_s``: ``flexjoint.simulate(..., solver="arm-compiled-rk4", dt=1e-3)``, as
  ``arm compare`` runs it; median of ``--repeats`` warm calls (the first call reported as
  ``first_call_s``);
* ``mujoco_s``: MuJoCo RK4 at 1e-4 s stepping the same elastic model
  (:mod:`flexjoint.models.mujoco_model`), the controller evaluated in Python at every sample
  instant (5 MuJoCo steps per sample, the torque held);
* ``diy_s``: scipy ``solve_ivp`` DOP853 (rtol 1e-9, atol 1e-11) with pinocchio ``aba`` on the
  planar2 URDF in the right-hand side, one solve per sample period, the torque held.

``max_abs_error_rad`` (and the peers' ``*_max_abs_error_rad``): max link-angle error against a
tight DIY run (rtol = atol = 1e-12) at flexjoint's output times: the accuracy the ratios are
matched at.

``arm_ur5``: the same on UR5 for the move (0, −90, 90, −90, −90, 0)° -> (30, −60, 60, −90, −90,
0)° (``dt = 1e-3`` s, as ``arm compare`` runs it), flexjoint against the DIY only
(``ratio_diy``).

``--compare``: ``arm_compare_planar2`` / ``arm_compare_ur5``: wall (``flexjoint_s``) and CPU
time of ``flexjoint arm compare`` (planar2 ``--goal 60 -30``; UR5 the move above; defaults,
``--quick`` with ``--quick``) in a fresh process, with the load average before and after and
the planners meeting the target.

``benchmarks/run.py --cases arm_planar2,arm_ur5,arm_compare_planar2,arm_compare_ur5 --json FILE``
runs the same functions and writes these keys into the issue-25 JSON with their targets.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

import flexjoint as fj
from flexjoint.models.arm import ElasticJointArm, robot_data_dir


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


def _loop_case(robot: str, start_deg, goal_deg):
    """The closed loop of ``arm compare``'s nominal case: the quintic's static motor
    reference, the default ``pd-feedforward`` loop sampled at 2 kHz (zero-order hold),
    1.5 s move + 1.5 s settle, from rest on the reference's start."""
    from flexjoint.analysis.arm_vibration import make_arm_controller
    from flexjoint.optimize.arm_problem import ArmMove, plan_quintic

    arm = ElasticJointArm.from_robot(robot).replace(torque_limit=np.inf)
    move = ArmMove(arm, np.radians(start_deg), np.radians(goal_deg), t_f=1.5, settle=1.5)
    plan = plan_quintic(move)
    ref = plan.motor_reference
    ctrl = make_arm_controller("pd-feedforward", arm, move.goal, ref)
    th0 = ref.evaluate(np.zeros(()), 1)
    q0 = plan.link_plan.evaluate(np.zeros(()), 0)[0]
    # links at rest for the motors on θ_d(0): K(θ − q) = g(q) (Newton)
    q = np.array(q0, dtype=float)
    for _ in range(50):
        r = arm.K * (th0[0] - q) - arm.links.gravity(q)
        dq = np.linalg.solve(-np.diag(arm.K) - arm.links.gravity_jacobian(q), -r)
        q = q + dq
        if np.max(np.abs(dq)) < 1e-14:
            break
    n = arm.n_joints
    x0 = np.concatenate([q, np.zeros(n), th0[0], np.zeros(n)])
    return arm, plan, ref, ctrl, x0, 3.0


def _sampled_torque(ctrl, ref, t, x, n):
    """The loop's held torque at a sample instant: τ_ff + K_p(θ_d − θ) + K_d(θ̇_d − θ̇)."""
    th = ref.evaluate(np.array(t), 1)
    return (np.asarray(ctrl.feedforward_torque(np.array(t)), dtype=float)
            + ctrl.kp * (th[0] - x[2 * n:3 * n]) + ctrl.kd * (th[1] - x[3 * n:]))


def _diy_sampled(urdf, arm, ctrl, ref, x0, t_end, ts, rtol, atol, substeps=None):
    """scipy DOP853 + pinocchio ``aba`` in the right-hand side, one solve per sample period
    (the torque held in between): what a user writes by hand. Returns states at the
    samples (k ts). ``substeps``: at least that many steps per period (``max_step``; the
    tight reference: a single 8th-order step per period already meets a loose tolerance)."""
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    n = arm.n_joints
    K, B, D, Dl, Fm = arm.K, arm.B, arm.D, arm.D_l, arm.F_m

    def rhs(t, x, tau):
        q, v, th_, thd = x[:n], x[n:2 * n], x[2 * n:3 * n], x[3 * n:]
        spring = K * (th_ - q) + D * (thd - v)
        qdd = pin.aba(model, data, q, v, spring - Dl * v)
        return np.concatenate([v, qdd, thd, (tau - spring - Fm * thd) / B])

    steps = int(round(t_end / ts))
    extra = {} if substeps is None else {"max_step": ts / substeps}
    out = np.empty((steps + 1, 4 * n))
    x = np.array(x0, dtype=float)
    out[0] = x
    for k in range(steps):
        tau = _sampled_torque(ctrl, ref, k * ts, x, n)
        sol = solve_ivp(rhs, (k * ts, (k + 1) * ts), x, method="DOP853", rtol=rtol,
                        atol=atol, args=(tau,), **extra)
        x = sol.y[:, -1]
        out[k + 1] = x
    return out


def bench_loop(robot: str, start_deg, goal_deg, *, dt: float, repeats: int,
               mujoco: bool) -> dict:
    """``arm_<robot>``: ``arm compare``'s nominal closed loop (quintic, static reference,
    pd-feedforward sampled at 2 kHz, 1.5 s move + 1.5 s settle) through ``flexjoint.simulate``
    on the compiled arm backend (``dt``: its step, as ``arm compare`` uses), against scipy
    DOP853 + pinocchio ``aba`` (rtol 1e-9, atol 1e-11, one solve per sample period) and
    (``mujoco``) MuJoCo RK4 at 1e-4 s stepping the same elastic model with the controller in
    Python at the sample instants. Link-angle errors against a tight DIY run (rtol = atol =
    1e-12, at least 4 steps per sample period)
    at flexjoint's output times."""
    arm, plan, ref, ctrl, x0, t_end = _loop_case(robot, start_deg, goal_deg)
    ts = float(ctrl.sample_time)
    n = arm.n_joints
    urdf = robot_data_dir() / f"{robot}.urdf"
    t0 = time.perf_counter()
    tight = _diy_sampled(urdf, arm, ctrl, ref, x0, t_end, ts, 1e-12, 1e-12, substeps=4)
    ref_s = time.perf_counter() - t0
    _log(f"{robot} tight reference: {ref_s:.1f} s")

    def run_fj():
        return fj.simulate(arm, ctrl, ref, t_span=(0.0, t_end), x0=x0, model=arm,
                           feedforward=plan.feedforward, dt=dt, solver="arm-compiled-rk4")

    t0 = time.perf_counter()
    run_fj()
    compile_s = time.perf_counter() - t0
    fj_s, r = _median_time(run_fj, repeats)
    k = np.rint(r.t / ts).astype(int)
    on = (np.abs(k * ts - r.t) < 1e-9) & (k < tight.shape[0])

    def err(y):
        return float(np.abs(y[:, :n] - tight[:, :n]).max())

    fj_err = float(np.abs(r.x[on, :n] - tight[k[on], :n]).max())
    _log(f"{robot} flexjoint: {fj_s:.4f} s, link error {fj_err:.2e} rad "
         f"(first call {compile_s:.2f} s)")
    out = {"flexjoint_s": fj_s, "max_abs_error_rad": fj_err, "first_call_s": compile_s,
           "reference_s": ref_s, "t_end_s": t_end, "sample_time_s": ts, "dt_s": dt,
           "backend": str(r.metadata.get("integrator"))}
    if mujoco:
        import mujoco as mjc

        from flexjoint.models.mujoco_model import build_mujoco_model

        mj_dt = 1e-4
        mj = build_mujoco_model(arm, timestep=mj_dt)
        per = int(round(ts / mj_dt))
        n_samples = int(round(t_end / ts))

        def run_mujoco():
            mj.set_state(x0)
            d = mj.data
            mjc.mj_forward(mj.model, d)
            ys = [mj.state()]
            for j in range(n_samples):
                d.qfrc_applied[mj.rotor_dof] = _sampled_torque(ctrl, ref, j * ts,
                                                               mj.state(), n)
                for _ in range(per):
                    mjc.mj_step(mj.model, d)
                ys.append(mj.state())
            return np.array(ys)

        mj_s, ym = _median_time(run_mujoco, 1)
        out.update(mujoco_s=mj_s, ratio_mujoco=mj_s / fj_s, mujoco_max_abs_error_rad=err(ym),
                   mujoco_timestep_s=mj_dt)
        _log(f"{robot} mujoco: {mj_s:.2f} s, link error {err(ym):.2e} rad")
    diy_s, yd = _median_time(lambda: _diy_sampled(urdf, arm, ctrl, ref, x0, t_end, ts,
                                                   1e-9, 1e-11), 1)
    out.update(diy_s=diy_s, ratio_diy=diy_s / fj_s, diy_max_abs_error_rad=err(yd))
    _log(f"{robot} diy: {diy_s:.2f} s, link error {err(yd):.2e} rad")
    return out


#: ``arm compare`` commands timed by ``--compare`` (fresh process each, warm numba cache)
COMPARES = {
    "arm_compare_planar2": ["arm", "compare", "--goal", "60", "-30", "--json"],
    "arm_compare_ur5": ["arm", "compare", "--robot", "ur5", "--start", "0", "-90", "90", "-90",
                        "-90", "0", "--goal", "30", "-60", "60", "-90", "-90", "0", "--json"],
}


def bench_compare(key: str, quick: bool = False) -> dict:
    """Wall and CPU time of one ``flexjoint arm compare`` in a fresh process, with the load
    average before and after, and its verdict (planners meeting the target)."""
    import os
    import resource
    import subprocess

    argv = [sys.executable, "-m", "flexjoint", *COMPARES[key], *(["--quick"] if quick else [])]
    load0 = os.getloadavg()[0]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(argv, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    out = {"flexjoint_s": wall, "cpu_s": cpu, "load_before": load0,
           "load_after": os.getloadavg()[0], "quick": quick, "exit_code": proc.returncode}
    if proc.returncode == 0:
        from flexjoint.experiments.arm_compare import target_verdict

        res = json.loads(proc.stdout)
        v = target_verdict(res)
        out["met_by"] = v["met_by"]
        out["band_grid_met_by"] = (v["band_grid"] or {}).get("met_by")
    else:
        out["stderr"] = proc.stderr.strip()[-500:]
    _log(f"{key}{' --quick' if quick else ''}: {wall:.1f} s wall, {cpu:.1f} s CPU, load "
         f"{load0:.1f} -> {out['load_after']:.1f}")
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", default=None, help="write the results to this JSON file")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--skip-ur5", action="store_true")
    p.add_argument("--skip-planar2", action="store_true")
    p.add_argument("--compare", action="store_true",
                   help="also time `flexjoint arm compare` on planar2 and UR5 (minutes each)")
    p.add_argument("--quick", action="store_true", help="with --compare: pass --quick too")
    args = p.parse_args(argv)
    out = {}
    if not args.skip_planar2:
        out["arm_planar2"] = bench_loop("planar2", [0.0, 0.0], [60.0, -30.0], dt=1e-3,
                                        repeats=args.repeats, mujoco=True)
    if not args.skip_ur5:
        out["arm_ur5"] = bench_loop("ur5", [0, -90, 90, -90, -90, 0], [30, -60, 60, -90, -90, 0],
                                    dt=1e-3, repeats=args.repeats, mujoco=False)
    if args.compare:
        for key in COMPARES:
            if key.endswith("ur5") and args.skip_ur5:
                continue
            out[key] = bench_compare(key, quick=args.quick)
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
