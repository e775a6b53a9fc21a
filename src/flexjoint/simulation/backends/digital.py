"""``"digital"``: the sampled single-joint loop with its measurement and actuation chain.

The controller's :class:`~flexjoint.control.interface.DigitalInterface` (delay, encoders,
rate by difference, noise, torque saturation and rate limit, motor-side sensing with an
observer) and the true plant's motor friction (:mod:`flexjoint.models.friction`), in the
numba kernel :mod:`flexjoint._compiled.digital` (batched over runs). ``solver="auto"`` picks
it whenever the chain is not ideal or the plant has friction (every other backend refuses
such a problem, :mod:`.digital_gate`); with the ideal chain it equals ``"rk4-zoh-compiled"``
bit for bit (tested).

What the result carries besides the usual histories: ``tau`` is the torque *applied* (after
delay and limits), ``s`` the law's sliding variable at the sample (from the measured or
estimated state), and ``result.signals`` holds ``"q_hat"``, ``"theta_hat"``,
``"theta_dot_hat"`` (what the law saw: the observer's estimate, or the measurement), held
between samples. ``metadata["integrator_stats"]["digital"]`` records the chain, the noise
seeds, the friction, the observer design (poles, gain) and the RK4 refinement.
"""

from __future__ import annotations

import math

import numpy as np

from flexjoint.control.finite_time import FiniteTimeNTSMC
from flexjoint.control.fixed_time import FixedTimeNTSMC
from flexjoint.control.interface import DigitalInterface
from flexjoint.models.friction import plant_friction
from flexjoint.models.plant import FlexibleJoint
from flexjoint.simulation.backends._kernel_common import arm_failure, numba_threads
from flexjoint.simulation.backends.compiled import failure_error, pack_runs
from flexjoint.simulation.registry import Backend, register_backend
from flexjoint.trajectories.polynomial import PolynomialTrajectory

__all__ = ["DigitalBackend", "pack_interface", "friction_refinement"]

#: RK4 resolution of the motor friction: ``max|dτ_f/dθ̇|/J_m · h <= FRICTION_H``
FRICTION_H = 0.5


def friction_refinement(plant, dt: float) -> int:
    """RK4 steps per substep that resolve the friction's slope (1 without friction)."""
    fr = plant_friction(plant)
    if fr is None:
        return 1
    return max(1, int(math.ceil(fr.max_slope() / plant.J_m * dt / FRICTION_H - 1e-12)))


def pack_interface(iface: DigitalInterface | None, model, sample_time: float, refine: int
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """``(iface row, obs (4, 6), model row, record)`` of one run for the kernel."""
    from flexjoint._compiled import digital as KD

    iface = DigitalInterface() if iface is None else iface
    row = np.zeros(KD.IFACE_N)
    row[KD.IF_DELAY] = iface.delay_samples
    row[KD.IF_MOTOR_Q] = iface.quantum("motor")
    row[KD.IF_LINK_Q] = iface.quantum("link")
    row[KD.IF_VEL_DIFF] = 1.0 if iface.velocity == "difference" else 0.0
    row[KD.IF_NOISE] = 1.0 if iface.noise_std > 0.0 else 0.0
    row[KD.IF_TAU_MAX] = math.inf if iface.torque_limit is None else iface.torque_limit
    row[KD.IF_RATE_MAX] = (math.inf if iface.torque_rate_limit is None
                           else iface.torque_rate_limit)
    row[KD.IF_REFINE] = refine
    obs = np.zeros((4, 6))
    record = {"interface": iface.to_dict(), "describe": iface.describe(), "refine": refine}
    if iface.sensing == "motor+observer" and model is not None:
        spec = iface.observer
        des = spec.design(model, sample_time)
        row[KD.IF_OBSERVER] = 1.0 if spec.kind == "luenberger" else 2.0
        obs[:, :4] = des.Phi
        obs[:, 4] = des.Gamma
        obs[:, 5] = des.M
        record["observer"] = des.to_dict()
        record["observer_describe"] = des.describe()
    mrow = (np.zeros(4) if model is None else
            np.array([model.K, model.J_m, model.J_l, model.Mgl], dtype=float))
    return row, obs, mrow, record


class DigitalBackend(Backend):
    """``simulate(..., solver="digital")`` (module docstring)."""

    name = "digital"
    fixed_step = True

    def supports(self, problem) -> str | None:
        from flexjoint.models.arm import ElasticJointArm

        if isinstance(problem.plant, ElasticJointArm):
            return _arm_supports(problem)
        if not isinstance(problem.plant, FlexibleJoint) or not isinstance(problem.model,
                                                                           FlexibleJoint):
            return "the digital backend simulates the single joint (JointParams plants) only"
        if any(type(c) not in (FixedTimeNTSMC, FiniteTimeNTSMC) for c in problem.controllers):
            return "the digital backend implements FixedTimeNTSMC and FiniteTimeNTSMC only"
        if not all(isinstance(tr, PolynomialTrajectory)
                   and type(tr).evaluate is PolynomialTrajectory.evaluate
                   for tr in problem.trajectories):
            return ("the digital backend takes PolynomialTrajectory references (HOTP, "
                    "quintic, Cubic)")
        if problem.feedforward == "measured":
            return "feedforward='measured' is not modelled by the digital backend"
        if not all(float(getattr(c, "sample_time", 0.0)) > 0.0 for c in problem.controllers):
            return ("the digital interface and the friction are simulated with a sampled "
                    "controller: give the controller sample_time > 0")
        return None

    def __call__(self, problem):
        from flexjoint._compiled import digital as KD
        from flexjoint.models.arm import ElasticJointArm

        if isinstance(problem.plant, ElasticJointArm):
            return _run_arm(problem)

        B = int(np.prod(problem.batch_shape)) if problem.batch_shape else 1
        nz = problem.n_states
        y0 = problem.y0.reshape(B, 4 + nz)
        pk = pack_runs(problem.plants, (problem.params,), problem.trajectories,
                       problem.controllers, problem.disturbances, y0, problem.t0, problem.t1,
                       problem.feedforward == "static")
        plants = problem.plants
        ctrls = problem.controllers
        T = problem.sample_time
        hold = int(problem.substeps)
        n_samples = problem.n_steps // hold + 1
        frics = np.zeros((B, 5))
        ifaces = np.zeros((B, KD.IFACE_N))
        obss = np.zeros((B, 4, 6))
        models = np.zeros((B, 4))
        records = []
        design_cache: dict = {}
        noisy = [getattr(ctrls[i if len(ctrls) > 1 else 0], "interface", None) for i in range(B)]
        any_noise = any(f is not None and f.noise_std > 0.0 for f in noisy)
        noises = np.zeros((B, n_samples if any_noise else 1, 2))
        for i in range(B):
            p = plants[i if len(plants) > 1 else 0]
            fr = plant_friction(p)
            if fr is not None:
                frics[i] = fr.packed()
            else:
                frics[i] = (0.0, 0.0, 0.0, 1.0, 1.0)
            refine = friction_refinement(p, problem.dt)
            iface = noisy[i]
            key = (id(iface), refine)
            if key not in design_cache:
                design_cache[key] = (iface, pack_interface(iface, problem.params, T, refine))
            ifaces[i], obss[i], models[i], rec = design_cache[key][1]
            rec = dict(rec)
            if fr is not None:
                rec["friction"] = fr.to_dict()
            if iface is not None and iface.noise_std > 0.0:
                rng = np.random.default_rng(iface.noise_seed)
                noises[i] = iface.noise_std * rng.standard_normal((n_samples, 2))
                rec["noise"] = {"std_rad": iface.noise_std, "seed": iface.noise_seed,
                                "generator": "numpy.random.default_rng(seed)."
                                             "standard_normal((samples, 2)) * std"}
            records.append(rec)
        keep_steps = problem.save_indices()
        keep = keep_steps.astype(np.int64)
        t_eval = problem.t0 + keep_steps * problem.dt
        N = t_eval.size
        out_y = np.full((B, N, 5), np.nan)
        out_aux = np.full((B, N, 4), np.nan)
        out_est = np.full((B, N, 4), np.nan)
        status = np.zeros(B, dtype=np.int64)
        t_fail = np.zeros(B)
        qty = np.full(B, -1, dtype=np.int64)
        n_s = np.zeros(B, dtype=np.int64)
        opts = problem.options
        if B == 1:
            r = KD.digital_integrate(pk.plants[0], frics[0], pk.refcs[0], pk.refss[0],
                                     pk.gains[0], pk.dists[0], pk.step_times[0], pk.y0[0],
                                     problem.t0, problem.dt, problem.n_steps, keep,
                                     opts.max_abs_state, out_y[0], out_aux[0], out_est[0],
                                     hold, ifaces[0], obss[0], models[0], noises[0])
            status[0], t_fail[0], qty[0], n_s[0] = r
        else:
            with numba_threads(opts.n_threads):
                KD.digital_batch(pk.plants, frics, pk.refcs, pk.refss, pk.gains, pk.dists,
                                 pk.step_times, pk.y0, problem.t0, problem.dt, problem.n_steps,
                                 keep, opts.max_abs_state, out_y, out_aux, out_est, hold,
                                 ifaces, obss, models, noises, status, t_fail, qty, n_s)
        bad = np.flatnonzero(status != 0)
        if bad.size and problem.on_failure != "flag":
            i = int(bad[0])
            raise failure_error("digital", status[i], t_fail[i], qty[i],
                                i if problem.batch_shape else None, problem.dt, opts.rtol)
        shape = (N, *problem.batch_shape)

        def arr(a, cols):
            return np.moveaxis(a[:, :, cols], 0, 1).reshape((*shape, -1))

        y = arr(out_y, slice(0, 4 + nz))
        info = {"backend": "digital", "n_steps": int(problem.n_steps), "y_owned": True,
                "n_samples": int(n_s.max()),
                "status": status.reshape(problem.batch_shape) if problem.batch_shape
                else int(status[0]),
                "control": (f"digital: zero-order hold, sample time {T:g} s ({hold} RK4 "
                            f"substeps), {records[0]['describe']}"),
                "digital": records if len(records) > 1 else records[0],
                "signals": {"tau": arr(out_aux, slice(0, 1)), "s": arr(out_aux, slice(1, 2)),
                            "q_hat": arr(out_est, slice(0, 1)),
                            "theta_hat": arr(out_est, slice(2, 3)),
                            "theta_dot_hat": arr(out_est, slice(3, 4))}}
        if bad.size:
            i = int(bad[0])
            info["message"] = str(failure_error("digital", status[i], t_fail[i], qty[i],
                                                i if problem.batch_shape else None,
                                                problem.dt, opts.rtol))
        if problem.on_failure == "flag":
            fs = np.full(B, problem.n_steps + 1, dtype=np.int64)
            for i in bad:
                late = np.flatnonzero(np.isnan(out_y[i, :, 0]))
                fs[i] = keep_steps[late[0]] if late.size else problem.n_steps
            info["failed_step"] = fs.reshape(problem.batch_shape)
        return t_eval, y, info


def _nominal_arm(arm):
    """The arm without its FrictionArm friction (what the arm kernels model)."""
    from flexjoint.models.arm import ElasticJointArm

    if type(arm) is ElasticJointArm:
        return arm
    keys = ("links", "K", "B", "D", "D_l", "F_m", "torque_limit", "gear_ratio", "name")
    return ElasticJointArm(**{k: getattr(arm, k) for k in keys})


def _arm_supports(problem) -> str | None:
    """The arm kernels' own conditions (``"arm-compiled-rk4"``), plus full sensing."""
    import dataclasses

    from flexjoint.simulation.registry import available_backends, get_backend

    for c in problem.controllers:
        iface = getattr(c, "interface", None)
        if iface is not None and iface.sensing != "full" and \
                getattr(iface.observer, "kind", "") not in ("nonlinear", "luenberger"):
            return ("the digital arm loop observes with the NonlinearObserver or the "
                    "LuenbergerObserver")
        if not float(getattr(c, "sample_time", 0.0)) > 0.0:
            return ("the digital interface and the friction are simulated with a sampled "
                    "controller: give the controller sample_time > 0")
    if "arm-compiled-rk4" not in available_backends():
        return "the arm kernels are not registered"
    plain = tuple(c.with_interface(None) for c in problem.controllers)
    shim = dataclasses.replace(problem, controllers=plain, controller=plain[0],
                               plant=_nominal_arm(problem.plant))
    return get_backend("arm-compiled-rk4").supports(shim)


_ARM_DESIGNS: dict = {}


def _arm_design(spec, model, pose: tuple, T: float):
    """``spec.design_arm(model, pose, T)``, cached on (spec, model, pose, T) (a robust
    multi-output placement takes ~1 s; a study repeats it for every run of a rate)."""
    key = (spec, id(model), pose, float(T))
    hit = _ARM_DESIGNS.get(key)
    if hit is not None and hit[0] is model:
        return hit[1]
    des = spec.design_arm(model, np.asarray(pose), T)
    if len(_ARM_DESIGNS) > 64:
        _ARM_DESIGNS.clear()
    _ARM_DESIGNS[key] = (model, des)
    return des


def _run_arm(problem):
    """One arm run through :func:`flexjoint._compiled.digital.arm_digital_rk4`."""
    from flexjoint._compiled import digital as KD
    from flexjoint._compiled.arm import (
        MODE_CODES,
        pack_gains,
        pack_model_chain,
        pack_plan,
        pack_planar2,
        pack_tabulated_plan,
    )
    from flexjoint.models.friction import joint_frictions
    from flexjoint.models.links import Planar2Links
    from flexjoint.simulation.backends.arm import _plan_and_mode, _tabulated

    plant, model = _nominal_arm(problem.plant), problem.model
    n = plant.n_joints
    plan, mode = _plan_and_mode(problem)
    if isinstance(plant.links, Planar2Links):
        kind = 0
        pp, mp, chain = pack_planar2(plant), pack_planar2(model), np.zeros(1)
    else:
        kind = 1
        pp, mp, chain = pack_model_chain(plant, model)
    ctrl = problem.controllers[0]
    gains = np.stack([pack_gains(ctrl, j) for j in range(n)])
    refc, refs = (pack_tabulated_plan(plan, float(plan.t_f))[:2] if _tabulated(plan)
                  else pack_plan(plan))
    nz = problem.n_states
    y0 = np.zeros(5 * n)
    y0[:4 * n] = problem.y0[:4 * n]
    if nz:
        y0[4 * n:] = problem.y0[4 * n:4 * n + n]
    T = problem.sample_time
    hold = int(problem.substeps)
    t_eval = problem.save_times()
    keep = problem.save_indices().astype(np.int64)
    opts = problem.options
    out_y = np.full((t_eval.size, 5 * n), np.nan)
    out_aux = np.full((t_eval.size, 4 * n), np.nan)
    out_est = np.full((t_eval.size, 4 * n), np.nan)
    frs = joint_frictions(problem.plant, n)
    frics = np.array([f.packed() if f is not None else (0.0, 0.0, 0.0, 1.0, 1.0) for f in frs])
    iface = getattr(ctrl, "interface", None)
    row, _obs, _m, rec = pack_interface(iface, None, T, 1)
    n_samples = problem.n_steps // hold + 1
    if iface is not None and iface.noise_std > 0.0:
        rng = np.random.default_rng(iface.noise_seed)
        noise = iface.noise_std * rng.standard_normal((n_samples, 2 * n))
        rec["noise"] = {"std_rad": iface.noise_std, "seed": iface.noise_seed,
                        "generator": "numpy.random.default_rng(seed).standard_normal("
                                     "(samples, 2n)) * std (θ then q per joint)"}
    else:
        noise = np.zeros((1, 2 * n))
    if any(f is not None for f in frs):
        rec["friction"] = [None if f is None else f.to_dict() for f in frs]
    obsM = np.zeros((4 * n, n))
    obsL = np.zeros((4 * n, 5 * n + 2))     # [Φ | Γ | x* | τ*] of the Luenberger prediction
    xinit = np.zeros(4 * n)
    if iface is not None and iface.sensing == "motor+observer":
        th0 = y0[2 * n:3 * n] + (noise[0, :n] if noise.shape[0] > 1 else 0.0)
        dq = iface.quantum("motor")
        if dq > 0.0:
            th0 = dq * np.floor(th0 / dq + 0.5)          # the kernel's first reading
        q0 = th0.copy()                                  # at rest: θ = q + K⁻¹ g(q)
        for _ in range(50):
            q0 = th0 - np.asarray(model.links.gravity(q0), dtype=float) / model.K
        # the gain of the model linearised at rest at the move's start (what the drive's
        # designer knows; one design per model, pose, rate and poles, cached)
        pose = tuple(float(np.asarray(tr.evaluate(problem.t0))[0]) for tr in plan.trajectories)
        des = _arm_design(iface.observer, model, pose, T)
        obsM = np.ascontiguousarray(des.M)
        xinit = np.concatenate([q0, np.zeros(n), th0, np.zeros(n)])
        if iface.observer.kind == "luenberger":
            obsL[:, :4 * n] = des.Phi
            obsL[:, 4 * n:5 * n] = des.Gamma
            obsL[:, 5 * n] = des.x_star
            obsL[:n, 5 * n + 1] = des.tau_star
        row[KD.IF_OBSERVER] = 1.0 if iface.observer.kind == "luenberger" else 2.0
        rec["observer"] = des.to_dict()
        rec["observer_describe"] = des.describe()
    st, t_fail, qi, ns = KD.arm_digital_rk4(
        kind, pp, mp, chain, refc, refs, MODE_CODES[mode], gains, y0, problem.t0, problem.dt,
        problem.n_steps, keep, opts.max_abs_state, out_y, out_aux, out_est, hold, row, frics,
        np.asarray(plant.B, dtype=float), noise, obsM, xinit, obsL)
    info = {"backend": "digital", "status": int(st), "reference_mode": mode,
            "n_steps": int(problem.n_steps), "n_samples": int(ns),
            "control": (f"digital: zero-order hold, sample time {T:g} s ({hold} RK4 substeps),"
                        f" {rec['describe']}"), "digital": rec}
    if st != 0:
        name, msg = arm_failure("digital", st, t_fail, qi, n,
                                "raise the encoder resolution or the rate, or choose gentler "
                                "gains")
        if problem.on_failure != "flag":
            from flexjoint.errors import SimulationDivergedError

            raise SimulationDivergedError(msg, time=float(t_fail), quantity=name)
        info["message"] = msg
        late = np.flatnonzero(t_eval > t_fail)
        info["failed_step"] = (problem.save_indices()[late[0]] if late.size
                               else problem.n_steps)
    y = out_y[:, :4 * n + n * nz]
    info["signals"] = {"tau": out_aux[:, :n], "s": out_aux[:, n:2 * n],
                       "q_hat": out_est[:, :n], "theta_hat": out_est[:, 2 * n:3 * n],
                       "theta_dot_hat": out_est[:, 3 * n:]}
    return t_eval, y, info


register_backend(DigitalBackend())
