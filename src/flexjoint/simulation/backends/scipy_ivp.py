"""``"scipy"``: adaptive :func:`scipy.integrate.solve_ivp` over the flattened batch.

The accuracy reference for the fixed-time NTSMC (``options["scipy_method"]``, default
``"DOP853"``, with ``rtol``/``atol``). Adaptive step control crawls on the finite-time law
(non-Lipschitz) and on a sliding surface reached in finite time: use it for verification.
"""

from __future__ import annotations

import numpy as np

from flexjoint.errors import SimulationDivergedError
from flexjoint.simulation.registry import register_backend
from flexjoint.simulation.result import Status


def _supports(problem):
    if problem.on_failure != "raise":
        return ("on_failure='flag' needs a fixed-step backend (one failed run would stop the "
                "adaptive solver of the whole batch); use solver='rk4' or 'rk4-compiled'")
    return None


def scipy_backend(problem):
    """Adaptive :func:`scipy.integrate.solve_ivp` over the flattened batch."""
    from scipy.integrate import solve_ivp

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
