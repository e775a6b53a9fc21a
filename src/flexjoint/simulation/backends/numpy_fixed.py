"""Fixed-step numpy backends: ``"rk4"`` and ``"rk4-zoh"`` (any plant of the Plant protocol).

``"rk4"``
    Classical Runge-Kutta on the fixed grid, the control law evaluated at every stage: the
    readable reference (vectorised over the batch). Suits both controllers; the right choice
    for the finite-time NTSMC, whose ``sig(e2)^{0.3}`` is not Lipschitz at ``e2 = 0``.
``"rk4-zoh"``
    Sampled (digital) controller: the law is evaluated once per step and held (zero-order
    hold) while RK4 integrates the plant; controller states advance by ``dt · ż(t_k)``. Unlike
    ``"rk4"`` it has no spurious fixed points of the RK4 map for the non-Lipschitz laws;
    instead the discrete loop chatters, as a real sampled sliding-mode controller does.
"""

from __future__ import annotations

from contextlib import nullcontext

import numpy as np

from flexjoint.simulation.backends.digital_gate import needs_digital
from flexjoint.simulation.registry import register_backend
from flexjoint.simulation.result import Status

__all__ = ["FailureGuard"]


class FailureGuard:
    """Divergence handling of the fixed-step numpy backends (``problem.on_failure``).

    ``"raise"``: the first state beyond ``max_abs_state`` (or not finite) raises. ``"flag"``:
    that batch member is marked failed at this step, its state is reset to 0 so that it
    cannot poison the others, and its saved states are set to NaN from the failure on by
    :meth:`finish`.
    """

    def __init__(self, problem):
        self.problem = problem
        self.flag = problem.on_failure == "flag"
        self.failed_step = np.full(problem.batch_shape, problem.n_steps + 1, dtype=np.int64)

    def check(self, step: int, t: float, y: np.ndarray) -> None:
        lim = self.problem.max_abs_state
        if np.abs(y).max() <= lim:
            return
        if not self.flag:
            raise self.problem.diverged(t, y)
        bad = ~np.all(np.abs(y) <= lim, axis=-1)
        new = bad & (self.failed_step > self.problem.n_steps)
        self.failed_step = np.where(new, step, self.failed_step)
        y[bad] = 0.0

    def finish(self, out: np.ndarray, info: dict) -> dict:
        if self.flag:
            keep = self.problem.save_indices()
            late = keep.reshape((-1,) + (1,) * self.failed_step.ndim) >= self.failed_step
            out[late] = np.nan
            info["failed_step"] = self.failed_step
            info["status"] = np.where(self.failed_step <= self.problem.n_steps,
                                      int(Status.DIVERGED), int(Status.SUCCESS))
        return info


def _setup(problem, times: np.ndarray):
    """Reference ``R`` (3, len(times), *batch, n), joint disturbance ``D`` (None if zero), the
    saved step indices, the output buffer (first row = y0), the state and the guard."""
    R = problem.reference(times)
    D = None if problem.disturbance_is_zero else problem.joint_disturbance(times)
    keep = problem.save_indices()
    out = np.empty((keep.size, *problem.y0.shape))
    y = problem.y0.copy()
    out[0] = y
    return R, D, keep, out, y, FailureGuard(problem)


def rk4(problem):
    """Classical RK4 on the fixed grid; the reference and d are precomputed at half steps."""
    n, dt = problem.n_steps, problem.dt
    half = problem.t0 + 0.5 * dt * np.arange(2 * n + 1)
    R, D, keep, out, y, guard = _setup(problem, half)   # R: ``(3, 2n+1, *batch, nj)``
    j = 1
    rhs = problem.rhs
    t0 = problem.t0
    with np.errstate(all="ignore") if guard.flag else nullcontext():
        for k in range(n):
            t = t0 + k * dt
            i = 2 * k
            if D is None:
                d0 = d1 = d2 = 0.0
            else:
                d0, d1, d2 = D[i], D[i + 1], D[i + 2]
            r1 = R[:, i + 1]
            k1 = rhs(t, y, R[:, i], d0)
            k2 = rhs(t + 0.5 * dt, y + (0.5 * dt) * k1, r1, d1)
            k3 = rhs(t + 0.5 * dt, y + (0.5 * dt) * k2, r1, d1)
            k4 = rhs(t + dt, y + dt * k3, R[:, i + 2], d2)
            y = y + (dt / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
            guard.check(k + 1, t + dt, y)
            if j < keep.size and keep[j] == k + 1:
                out[j] = y
                j += 1
    return problem.save_times(), out, guard.finish(out, {"n_steps": n,
                                                         "n_rhs_evaluations": 4 * n})


def rk4_zoh(problem):
    """Digital controller: law evaluated at the samples ``t_k`` (every ``problem.substeps``
    steps) and held; RK4 on the plant."""
    n, dt = problem.n_steps, problem.dt
    m = max(1, int(problem.substeps))
    t_grid = problem.t0 + dt * np.arange(n + 1)
    R, D, keep, out, y, guard = _setup(problem, t_grid)  # R: ``(3, n+1, *batch, nj)``
    j = 1
    plant = problem.plant_rhs
    nx = 4 * problem.n_joints
    with np.errstate(all="ignore") if guard.flag else nullcontext():
        for k in range(n):
            t = problem.t0 + k * dt
            x, z = problem.split(y)
            if k % m == 0:                    # a sample: the law at t_k, then held
                _u, tau, zd, _sig = problem.control(t, x, z, R[:, k])
                d = 0.0 if D is None else D[k]    # disturbance sampled like the control
            k1 = plant(x, tau, d)
            k2 = plant(x + 0.5 * dt * k1, tau, d)
            k3 = plant(x + 0.5 * dt * k2, tau, d)
            k4 = plant(x + dt * k3, tau, d)
            zn = y[..., nx:] + dt * np.broadcast_to(zd, z.shape).reshape(y[..., nx:].shape)
            y = np.concatenate([x + (dt / 6.0) * (k1 + 2.0 * (k2 + k3) + k4), zn], axis=-1)
            guard.check(k + 1, t + dt, y)
            if j < keep.size and keep[j] == k + 1:
                out[j] = y
                j += 1
    return problem.save_times(), out, guard.finish(
        out, {"n_steps": n, "control": f"zero-order hold, sample time {m * dt:g} s ({m} RK4 "
                                       "substeps)"})


register_backend("rk4", rk4, supports=needs_digital)
register_backend("rk4-zoh", rk4_zoh, supports=needs_digital)
