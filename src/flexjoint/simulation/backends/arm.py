"""Compiled elastic-joint arm backends of :func:`flexjoint.simulate` (issue 11).

``"arm-compiled"``
    Adaptive DOP853 (rtol/atol of the options, dense output on the ``dt`` grid, exact steps
    onto each joint's ``t_f``) of :func:`flexjoint._compiled.arm.arm_dop853`.
``"arm-compiled-rk4"``
    Fixed-step RK4 on the problem's grid (:func:`flexjoint._compiled.arm.arm_rk4`): for the
    finite-time NTSMC (non-Lipschitz).

They run an :class:`~flexjoint.models.arm.ElasticJointArm` over
:class:`~flexjoint.models.links.Planar2Links` (closed form) or
:class:`~flexjoint.models.links.URDFLinks` (compiled serial chain), one run (no batch), no
disturbance, one controller (fixed-time NTSMC, finite-time NTSMC, PD + gravity or motor PD +
feed-forward) shared by
the joints, and a joint-space plan of polynomial trajectories (or input-shaped polynomial
trajectories) with ``feedforward="none"`` or ``"static"``, or an
:class:`~flexjoint.trajectories.arm_feedforward.ArmMotorReference` (exact, static or none)
with ``feedforward="none"``. Other plans with ``evaluate(t, 2)`` that are at rest after their
``t_f`` (the time-varying shaped plan) run as a tabulated C² piecewise quintic
(:func:`flexjoint._compiled.arm.pack_tabulated_plan`, knots every 2 ms; not with the exact
reference). :meth:`ArmBackend.supports` says why not otherwise.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from flexjoint.errors import SimulationDivergedError
from flexjoint.simulation.backends._kernel_common import ARM_STATE_NAMES as _NAMES
from flexjoint.simulation.backends.digital_gate import needs_digital
from flexjoint.simulation.registry import Backend, register_backend

__all__ = ["ArmBackend"]


#: the adaptive kernels stop a run whose link error to its plan grew by more than this [rad]
#: (the driver's envelope, :data:`flexjoint.simulation.driver.ENVELOPE_RAD`, tested equal)
#: instead of integrating the runaway to the end
ENVELOPE_RAD = math.pi


def _pack_reference(plan):
    """``(coefficients, segments, knots)`` of the plan for the arm kernels: a tabulated plan
    (e.g. the time-varying shaped plan) as a C² piecewise quintic through its samples, else
    its own polynomial segments (no knots)."""
    from flexjoint._compiled.arm import pack_plan, pack_tabulated_plan

    if _tabulated(plan):
        return pack_tabulated_plan(plan, float(plan.t_f))
    refc, refs = pack_plan(plan)
    return refc, refs, np.zeros(0)


def _plan_and_mode(problem):
    """``(JointSpacePlan, mode)`` or ``(None, reason)``."""
    from flexjoint._compiled.arm import compiled_trajectory
    from flexjoint.trajectories.arm_feedforward import ArmMotorReference
    from flexjoint.trajectories.joint_space import JointSpacePlan

    if len(problem.trajectories) != 1:
        return None, "a batch of references"
    ref = problem.trajectories[0]
    if isinstance(ref, ArmMotorReference):
        if problem.feedforward != "none":
            return None, ("an ArmMotorReference is already a motor reference: use "
                          "feedforward='none'")
        if ref.arm is not problem.model:
            return None, "the ArmMotorReference was built on another model than model="
        plan, mode = ref.plan, ref.mode
    elif isinstance(ref, JointSpacePlan):
        if problem.feedforward not in ("none", "static"):
            return None, f"feedforward={problem.feedforward!r}"
        plan, mode = ref, problem.feedforward
    else:
        return None, f"reference of type {type(ref).__name__}"
    if not all(compiled_trajectory(tr) for tr in plan.trajectories):
        why = _tabulable(plan, mode)
        if why:
            return None, why
    return plan, mode


def _tabulated(plan) -> bool:
    """Whether the kernels get ``plan`` as a tabulated piecewise quintic."""
    from flexjoint._compiled.arm import compiled_trajectory

    return not all(compiled_trajectory(tr) for tr in plan.trajectories)


def _tabulable(plan, mode) -> str:
    """Why a non-polynomial plan cannot be tabulated for the kernels ('' = it can)."""
    if mode == "exact":
        return ("non-polynomial joint trajectories with the exact motor reference (it needs "
                "the 4th derivative; tabulated plans are C² only)")
    t_f = float(getattr(plan, "t_f", np.nan))
    if not (np.isfinite(t_f) and t_f > 0.0 and callable(getattr(plan, "evaluate", None))):
        return "non-polynomial joint trajectories without evaluate(t, 2) and a finite t_f"
    ev = np.asarray(plan.evaluate(np.array([t_f, t_f + 0.05, t_f + 1.0]), 2), dtype=float)
    if ev.ndim != 3 or not (np.allclose(ev[0], ev[0, 0], rtol=0.0, atol=1e-12)
                            and np.allclose(ev[1:], 0.0, atol=1e-9)):
        return "a non-polynomial plan that is not at rest after its t_f"
    return ""


def _envelope_message(j: int, t: float) -> str:
    """The message of a run the adaptive kernel stopped at the envelope (joint ``j``)."""
    return (f"the loop diverged: joint {j + 1}'s link error |q − q_d| exceeds the link "
            f"envelope π rad (+ its value at t0) at t={t:.4g} s (the adaptive kernel stopped "
            "there)")


class ArmBackend(Backend):
    """Compiled closed loop of an elastic-joint arm (see the module docstring)."""

    def __init__(self, name: str, fixed_step: bool):
        self.name = name
        self.fixed_step = fixed_step

    def supports(self, problem) -> str | None:
        from flexjoint.control.finite_time import FiniteTimeNTSMC
        from flexjoint.control.fixed_time import FixedTimeNTSMC
        from flexjoint.control.pd_feedforward import MotorPDFeedforward
        from flexjoint.control.pd_gravity import PDGravity
        from flexjoint.models.arm import ElasticJointArm
        from flexjoint.models.arm_batch import ArmBatch
        from flexjoint.models.links import Planar2Links, URDFLinks

        plant, model = problem.plant, problem.model
        if (why := needs_digital(problem)) is not None:     # a digital interface
            return why
        if isinstance(plant, ArmBatch):
            # a batch of arms of one structure under one controller model and one plan
            if not isinstance(model, ElasticJointArm):
                return "a batch of arms needs model= one ElasticJointArm (the controller's)"
            why = None
            for arm in plant.arms:
                one = dataclasses.replace(problem, plant=arm, batch_shape=())
                why = self.supports(one)
                if why is not None:
                    return f"arm of the batch: {why}"
            return None
        if not isinstance(plant, ElasticJointArm) or not isinstance(model, ElasticJointArm):
            return "plant and model must be ElasticJointArm"
        if isinstance(plant.links, Planar2Links):
            if not isinstance(model.links, Planar2Links):
                return "the model's links must be Planar2Links too"
        elif isinstance(plant.links, URDFLinks):
            if not (isinstance(model.links, URDFLinks) and model.links.path == plant.links.path):
                return "the model must use the same URDF as the plant"
            # a payload-scaled plant: the kernel gets both chains (pack_model_chain)
        else:
            return f"links of type {type(plant.links).__name__}"
        if problem.batch_shape:
            return "batched runs"
        if not problem.disturbance_is_zero:
            return "disturbances"
        if len(problem.controllers) != 1 or not isinstance(
                problem.controllers[0], (FixedTimeNTSMC, FiniteTimeNTSMC, PDGravity,
                                         MotorPDFeedforward)):
            return ("controllers other than one FixedTimeNTSMC, FiniteTimeNTSMC, PDGravity or "
                    "MotorPDFeedforward")
        ctrl = problem.controllers[0]
        if isinstance(ctrl, MotorPDFeedforward):
            # the kernel computes the feed-forward from the problem's own reference and model
            if ctrl.reference is not None and ctrl.reference is not problem.trajectories[0]:
                return "a MotorPDFeedforward whose feed-forward reference is not the tracked one"
            if not np.allclose(np.broadcast_to(ctrl.motor_inertia, model.B.shape), model.B,
                               rtol=1e-14, atol=0.0):
                return "a MotorPDFeedforward whose motor_inertia is not the model's B"
            if ctrl.reference is not None and not hasattr(ctrl.reference, "plan"):
                return "a MotorPDFeedforward reference without a link plan"
        plan, why = _plan_and_mode(problem)
        if plan is None:
            return why
        if why == "exact" and np.any(model.D != 0.0):
            return "the exact reference needs D = 0"
        return None

    def __call__(self, problem):
        from flexjoint._compiled.arm import (
            MODE_CODES,
            arm_dop853,
            arm_rk4,
            pack_gains,
            pack_model_chain,
            pack_planar2,
        )
        from flexjoint.models.arm_batch import ArmBatch
        from flexjoint.models.links import Planar2Links

        if isinstance(problem.plant, ArmBatch):
            return self._batch(problem)
        plant, model = problem.plant, problem.model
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
        refc, refs, knots = _pack_reference(plan)
        nz = problem.n_states
        y0 = np.zeros(5 * n)
        y0[:4 * n] = problem.y0[:4 * n]
        if nz:
            y0[4 * n:] = problem.y0[4 * n:4 * n + n]
        t_eval = problem.save_times()
        opts = problem.options
        out_y = np.zeros((t_eval.size, 5 * n))
        out_aux = np.zeros((t_eval.size, 4 * n))
        code = MODE_CODES[mode]
        if self.fixed_step:
            keep = problem.save_indices().astype(np.int64)
            # a digital controller: its law held over `substeps` RK4 steps (0: continuous)
            hold = int(problem.substeps) if problem.sample_time > 0.0 else 0
            st, t_fail, qi, n_rhs = arm_rk4(kind, pp, mp, chain, refc, refs, code, gains, y0,
                                            problem.t0, problem.dt, problem.n_steps, keep,
                                            opts.max_abs_state, out_y, out_aux, hold)
        else:
            # t0 + n·dt may round 1 ulp past t1, where the adaptive solver stops
            t_eval = np.minimum(t_eval, problem.t1)
            # exact steps onto every point where a plan is not smooth (ends, impulse times)
            pts = [b for tr in plan.trajectories
                   for b in (getattr(tr, "breakpoints", ()) or ()) + (tr.t_f,)] + list(knots)
            breaks = np.unique([b for b in pts if problem.t0 < b < problem.t1]).astype(float)
            st, t_fail, qi, n_rhs, _a, _r = arm_dop853(
                kind, pp, mp, chain, refc, refs, code, gains, y0, problem.t0, problem.t1,
                t_eval, breaks, opts.rtol, opts.atol, np.inf, opts.max_steps,
                opts.max_abs_state, out_y, out_aux, ENVELOPE_RAD)
        info = {"backend": self.name, "n_rhs_evaluations": int(n_rhs), "status": int(st),
                "reference_mode": mode}
        if st != 0:
            from flexjoint._compiled.closed_loop import STATUS_MESSAGES

            qi = int(qi)
            name = (f"{_NAMES[qi // n]}[{qi % n}]" if 0 <= qi < 5 * n else
                    f"tau[{qi - 5 * n}]" if 5 * n <= qi < 6 * n else
                    f"q[{-2 - qi}]" if qi <= -2 else "step size")
            msg = (_envelope_message(-2 - qi, float(t_fail)) if qi <= -2 else
                   f"{self.name} simulation failed at t={float(t_fail):.6g} s: "
                   f"{STATUS_MESSAGES.get(int(st), 'failure')} ({name}); reduce dt or the "
                   "tolerances, cross-check with solver='scipy', or choose gentler gains")
            if problem.on_failure != "flag":
                raise SimulationDivergedError(msg, time=float(t_fail), quantity=name)
            info["message"] = msg
            late = np.flatnonzero(t_eval > t_fail)
            info["failed_step"] = (problem.save_indices()[late[0]] if late.size
                                   else problem.n_steps)
            out_y[late] = np.nan
            out_aux[late] = np.nan
        y = out_y[:, :4 * n + n * nz]
        info["signals"] = {"tau": out_aux[:, :n], "s": out_aux[:, n:2 * n]}
        self._step_info(problem, info)
        return t_eval, y, info


    def _step_info(self, problem, info) -> None:
        """The fixed-step run's step count and, for a sampled controller, its hold."""
        if self.fixed_step:
            info["n_steps"] = int(problem.n_steps)
            if problem.sample_time > 0.0:
                info["control"] = (f"zero-order hold, sample time {problem.sample_time:g} s "
                                   f"({problem.substeps} RK4 substeps)")

    def _batch(self, problem):
        """A batch of arms (:class:`~flexjoint.models.arm_batch.ArmBatch`) in one kernel call
        (:func:`flexjoint._compiled.arm.arm_rk4_batch` / ``arm_dop853_batch``): the packing
        of the single run per arm, ``numba.prange`` over the arms."""
        from flexjoint._compiled.arm import (
            MODE_CODES,
            arm_dop853_batch,
            arm_rk4_batch,
            pack_arm_batch,
            pack_gains,
        )
        from flexjoint.simulation.backends._kernel_common import numba_threads

        model = problem.model
        n = model.n_joints
        B = int(np.prod(problem.batch_shape)) if problem.batch_shape else 1
        arms = problem.plant.arms
        if len(arms) not in (1, B):
            from flexjoint.errors import InvalidParameterError

            raise InvalidParameterError(
                f"a batch of {len(arms)} arms with {B} initial states; give one x0 row per "
                "arm (or one arm)")
        arms = arms * B if len(arms) == 1 else arms
        plan, mode = _plan_and_mode(problem)
        kind, P, M, C = pack_arm_batch(arms, model)
        ctrl = problem.controllers[0]
        gains = np.stack([pack_gains(ctrl, j) for j in range(n)])
        refc, refs, knots = _pack_reference(plan)
        nz = problem.n_states
        Y = np.asarray(problem.y0, dtype=float).reshape(B, -1)
        y0 = np.zeros((B, 5 * n))
        y0[:, :4 * n] = Y[:, :4 * n]
        if nz:
            y0[:, 4 * n:] = Y[:, 4 * n:4 * n + n]
        t_eval = problem.save_times()
        opts = problem.options
        out_y = np.zeros((B, t_eval.size, 5 * n))
        out_aux = np.zeros((B, t_eval.size, 4 * n))
        status = np.zeros(B, dtype=np.int64)
        t_fail = np.zeros(B)
        qty = np.full(B, -1, dtype=np.int64)
        n_rhs = np.zeros(B, dtype=np.int64)
        code = MODE_CODES[mode]
        with numba_threads(opts.n_threads):
            if self.fixed_step:
                keep = problem.save_indices().astype(np.int64)
                hold = int(problem.substeps) if problem.sample_time > 0.0 else 0
                dts = np.full(B, problem.dt)
                steps = np.full(B, problem.n_steps, dtype=np.int64)
                keeps = np.tile(keep, (B, 1))
                holds = np.full(B, hold, dtype=np.int64)
                per = problem.extra.get("run_substeps")
                if hold and per is not None and len(per) in (1, B) and np.all(keep % hold == 0):
                    # each arm on its own substeps (as its single run): the saved samples
                    # are the same instants on every arm's grid
                    m_b = np.broadcast_to(np.asarray(per, dtype=np.int64), (B,))
                    n_samples = problem.n_steps // hold
                    holds = m_b.copy()
                    steps = n_samples * m_b
                    dts = problem.sample_time / m_b
                    keeps = np.ascontiguousarray((keep // hold)[None, :] * m_b[:, None])
                arm_rk4_batch(kind, P, M, C, refc, refs, code, gains, y0, problem.t0, dts,
                              steps, keeps, opts.max_abs_state, out_y, out_aux, holds, status,
                              t_fail, qty, n_rhs)
            else:
                t_eval = np.minimum(t_eval, problem.t1)
                pts = [b for tr in plan.trajectories
                       for b in (getattr(tr, "breakpoints", ()) or ()) + (tr.t_f,)] + list(knots)
                breaks = np.unique([b for b in pts if problem.t0 < b < problem.t1]
                                   ).astype(float)
                arm_dop853_batch(kind, P, M, C, refc, refs, code, gains, y0, problem.t0,
                                 problem.t1, t_eval, breaks, opts.rtol, opts.atol, np.inf,
                                 opts.max_steps, opts.max_abs_state, out_y, out_aux,
                                 ENVELOPE_RAD, status, t_fail, qty, n_rhs)
        info = {"backend": self.name, "n_rhs_evaluations": int(n_rhs.sum()),
                "status": status.reshape(problem.batch_shape), "reference_mode": mode}
        bad = np.flatnonzero(status != 0)
        if bad.size:
            from flexjoint._compiled.closed_loop import STATUS_MESSAGES

            i = int(bad[0])
            qi = int(qty[i])
            name = (f"{_NAMES[qi // n]}[{qi % n}]" if 0 <= qi < 5 * n else
                    f"tau[{qi - 5 * n}]" if 5 * n <= qi < 6 * n else
                    f"q[{-2 - qi}]" if qi <= -2 else "step size")
            msg = (f"batch run {i}: " + _envelope_message(-2 - qi, float(t_fail[i]))
                   if qi <= -2 else
                   f"{self.name} simulation failed in batch run {i} at t={float(t_fail[i]):.6g}"
                   f" s: {STATUS_MESSAGES.get(int(status[i]), 'failure')} ({name}); reduce dt or "
                   "the tolerances, cross-check with solver='scipy', or choose gentler gains")
            if problem.on_failure != "flag":
                raise SimulationDivergedError(msg, time=float(t_fail[i]), quantity=name)
            info["message"] = msg
            fs = np.full(B, problem.n_steps + 1, dtype=np.int64)
            for b in bad:
                late = np.flatnonzero(t_eval > t_fail[b])
                fs[b] = problem.save_indices()[late[0]] if late.size else problem.n_steps
                out_y[b, late] = np.nan
                out_aux[b, late] = np.nan
            info["failed_step"] = fs.reshape(problem.batch_shape)
        y = np.moveaxis(out_y[:, :, :4 * n + n * nz], 0, 1)          # (N, B, ...)
        a = np.moveaxis(out_aux, 0, 1)
        info["signals"] = {"tau": a[..., :n], "s": a[..., n:2 * n]}
        self._step_info(problem, info)
        return t_eval, y, info


register_backend(ArmBackend("arm-compiled", fixed_step=False))
register_backend(ArmBackend("arm-compiled-rk4", fixed_step=True))
