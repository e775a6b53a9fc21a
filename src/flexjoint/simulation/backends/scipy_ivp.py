"""``"scipy"``: adaptive :func:`scipy.integrate.solve_ivp` over the flattened batch.

The accuracy reference for the fixed-time NTSMC (``options["scipy_method"]``, default
``"DOP853"``, with ``rtol``/``atol``). Adaptive step control crawls on the finite-time law
(non-Lipschitz) and on a sliding surface reached in finite time: use it for verification.
"""

from __future__ import annotations

import numpy as np

from flexjoint.errors import SimulationDivergedError
from flexjoint.simulation.backends.digital_gate import needs_digital
from flexjoint.simulation.registry import register_backend
from flexjoint.simulation.result import Status


def _supports(problem):
    if (why := needs_digital(problem)) is not None:     # a digital interface or friction
        return why
    if problem.on_failure != "raise":
        return ("on_failure='flag' needs a fixed-step backend (one failed run would stop the "
                "adaptive solver of the whole batch); use solver='rk4' or 'rk4-compiled'")
    return None


def _sampled(problem):
    """A digital controller: the law at every sample ``t_k = t0 + k·T_s`` from the state
    there, its torque and ż held while :func:`~scipy.integrate.solve_ivp` integrates the plant
    from ``t_k`` to ``t_{k+1}`` (the independent reference of the compiled sampled path)."""
    from scipy.integrate import solve_ivp

    method = problem.options.scipy_method
    ts = problem.sample_time
    t_eval = problem.save_times()
    n_samples = int(round((problem.t1 - problem.t0) / ts))
    y = problem.y0.copy()
    shape_x = y[..., :4 * problem.n_joints].shape
    nx = 4 * problem.n_joints
    out = np.full((t_eval.size, *y.shape), np.nan)
    j = 0
    nfev = 0
    zero = problem.disturbance_is_zero
    for k in range(n_samples):
        tk = problem.t0 + k * ts
        tk1 = problem.t1 if k == n_samples - 1 else problem.t0 + (k + 1) * ts
        x, z = problem.split(y)
        _u, tau, zd, _sig = problem.control(tk, x, z, problem.reference(tk))
        d = 0.0 if zero else problem.joint_disturbance(tk)
        while j < t_eval.size and t_eval[j] <= tk + 1e-12 * max(1.0, abs(tk)):
            out[j] = y
            j += 1
        inside = t_eval[(t_eval > tk + 1e-12 * max(1.0, abs(tk))) & (t_eval < tk1)]
        sol = solve_ivp(lambda _t, xf, tq, dd: problem.plant_rhs(xf.reshape(shape_x), tq,
                                                                  dd).ravel(),
                        (tk, tk1), x.ravel(), method=method, rtol=problem.rtol,
                        atol=problem.atol, t_eval=np.append(inside, tk1), args=(tau, d))
        nfev += int(sol.nfev)
        if not sol.success:
            raise SimulationDivergedError(
                f"scipy solve_ivp ({method}) failed at t={tk:g} s: {sol.message}",
                time=float(tk), quantity="integrator")
        zrate = np.broadcast_to(zd, z.shape).reshape(y[..., nx:].shape)
        for i in range(inside.size):
            zi = y[..., nx:] + (inside[i] - tk) * zrate
            out[j] = np.concatenate([sol.y[:, i].reshape(shape_x), zi], axis=-1)
            j += 1
        y = np.concatenate([sol.y[:, -1].reshape(shape_x), y[..., nx:] + (tk1 - tk) * zrate],
                           axis=-1)
        if not np.abs(y).max() <= problem.max_abs_state:
            raise problem.diverged(tk1, y)
    while j < t_eval.size:
        out[j] = y
        j += 1
    return t_eval, out, {"scipy_method": method, "nfev": nfev, "status": int(Status.SUCCESS),
                         "control": f"zero-order hold, sample time {ts:g} s (solve_ivp "
                                    "between samples)"}


def scipy_backend(problem):
    """Adaptive :func:`scipy.integrate.solve_ivp` over the flattened batch (a sampled
    controller: piecewise between its sample instants)."""
    from scipy.integrate import solve_ivp

    if problem.sample_time > 0.0:
        return _sampled(problem)

    shape = problem.y0.shape
    method = problem.options.scipy_method
    t_eval = problem.save_times()
    lim = problem.max_abs_state
    zero = problem.disturbance_is_zero

    def fun(t, yflat):
        y = yflat.reshape(shape)
        if not np.abs(y).max() <= lim:
            raise problem.diverged(t, y)
        d = 0.0 if zero else problem.joint_disturbance(t)
        return problem.rhs(t, y, problem.reference(t), d).ravel()

    sol = solve_ivp(fun, (problem.t0, problem.t1), problem.y0.ravel(), method=method,
                    t_eval=t_eval, rtol=problem.rtol, atol=problem.atol)
    if not sol.success:
        raise SimulationDivergedError(
            f"scipy solve_ivp ({method}) failed at t={sol.t[-1] if sol.t.size else problem.t0:g}"
            f" s: {sol.message}; use solver='rk4' or loosen rtol/atol",
            time=float(sol.t[-1]) if sol.t.size else problem.t0, quantity="integrator",
        )
    y = sol.y.T.reshape((t_eval.size, *shape))
    return t_eval, y, {"scipy_method": method, "nfev": int(sol.nfev),
                       "n_output_points": int(sol.t.size), "status": int(Status.SUCCESS),
                       "message": str(sol.message)}


register_backend("scipy", scipy_backend, supports=_supports, fixed_step=False)
