"""Tests that pin what the code claims, against independent counts (issue 22, item 7).

Each test here was checked to fail under a realistic mutation (listed in its docstring):

* the numpy backends' divergence guard stops a run at the step where a NaN enters the state,
  naming the non-finite state (a guard that lets NaN pass stops later, or never);
* the compiled DOP853's step-size controller: its accepted/rejected steps and right-hand-side
  count on a fixed problem equal an independent re-implementation of Hairer's DOP853 step
  control written here from the published algorithm (scipy's tableau, Hairer's error norm and
  controller), so a changed exponent or safety factor changes the count.
"""

from __future__ import annotations

import inspect
import math
import warnings

import numpy as np
import pytest
from scipy.integrate import DOP853
from scipy.integrate._ivp.rk import rk_step

import flexjoint as fj
from flexjoint.errors import DoubtfulSettingWarning, SimulationDivergedError
from flexjoint.simulation import simulate

P = fj.JointParams.paper()
REF = fj.HOTP(4.2146e-3, 2.928, math.radians(5), math.radians(45))


def _fixed(**kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        return fj.FixedTimeNTSMC(**kw)


def _continuous() -> dict:
    """``sample_time=0`` (the continuous-time law) where the controllers have a sample
    time, so these tests do not depend on the default of the day."""
    params = inspect.signature(fj.FixedTimeNTSMC).parameters
    return {"sample_time": 0.0} if "sample_time" in params else {}


# ---------------------------------------------------------------------------------------------
# (a) the numpy backend's divergence guard and NaN
# ---------------------------------------------------------------------------------------------
class _NaNAfter(fj.FixedTimeNTSMC):
    """The paper's fixed-time law whose control turns NaN for ``t > t_nan``: a NaN enters the
    state at a known RK4 step (the first whose stages reach past ``T_NAN``) and nowhere else."""

    def law(self, t, e1, e2, phi, z):
        u, zd, sig = super().law(t, e1, e2, phi, z)
        late = np.asarray(t > np.asarray(self.t_nan))     # (batch,) when the laws are stacked
        late = late.reshape(late.shape + (1,) * (np.ndim(u) - late.ndim))
        return np.where(late, np.nan, u), zd, sig


DT = 1e-3
T_NAN = 0.0505     # RK4 step 50 (t = 0.050 -> 0.051) is the first with a stage past it
NAN_STEP = 51      # state index (t = 0.051 s) that holds the first NaN


def _nan_law(t_nan=T_NAN):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        law = _NaNAfter(**_continuous())
    object.__setattr__(law, "t_nan", t_nan)
    return law


def test_nan_state_stops_the_run_at_that_step_naming_the_non_finite_state():
    """Mutation killed: ``FailureGuard.check`` returning when ``not max|y| > lim`` (NaN
    compares False: the guard lets NaN pass and the run stops later, if at all, with a
    misleading message or none)."""
    with pytest.raises(SimulationDivergedError) as info:
        simulate(P, _nan_law(), REF, (0.0, 0.2), dt=DT, solver="rk4", max_abs_state=1e6)
    err = info.value
    assert err.time == pytest.approx(NAN_STEP * DT, abs=1e-12)
    msg = str(err)
    assert "non-finite" in msg and f"t={NAN_STEP * DT:.6g} s" in msg
    assert err.quantity in msg and "nan" in msg


def test_nan_state_is_flagged_at_that_step():
    """``on_failure="flag"``: the run fails at exactly that step (its saved states finite
    before, NaN from there on), with a status and message instead of an exception.
    Mutation killed: ``bad = np.abs(y) > lim`` in the flag branch (a NaN member is never
    flagged: the run reports success with NaN states)."""
    r = simulate(P, _nan_law(), REF, (0.0, 0.2), dt=DT, solver="rk4", on_failure="flag",
                 max_abs_state=1e6)
    assert not r.success and int(np.asarray(r.status)) != 0 and "failed" in r.message
    x = np.asarray(r.x)
    assert np.all(np.isfinite(x[:NAN_STEP])) and np.all(np.isnan(x[NAN_STEP:]))
    healthy = simulate(P, _fixed(**_continuous()), REF, (0.0, 0.2), dt=DT, solver="rk4")
    np.testing.assert_array_equal(x[:NAN_STEP], healthy.x[:NAN_STEP])


# ---------------------------------------------------------------------------------------------
# (b) the compiled DOP853's step control, counted independently
# ---------------------------------------------------------------------------------------------
class _HairerPIDOP853(DOP853):
    """scipy's DOP853 with the step control of Hairer's ``dop853.f`` with Lund stabilisation
    ``beta``: an accepted step scales ``h`` by ``min(10, 0.9 err^-(1/8 - 0.2 beta)
    err_old^beta)`` (Hairer, Nørsett & Wanner, *Solving ODEs I*, sect. II.4, eq. 4.13;
    ``err_old = max(err, 1e-4)`` of the last accepted step, 1e-4 at the start), a rejected one
    by ``max(0.2, 0.9 err^-1/8)``, no increase right after a rejection. Everything else
    (tableau, error norm, initial step, dense output) is scipy's own code."""

    BETA = 0.04

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.err_old = 1e-4
        self.n_accepted = self.n_rejected = 0

    def _step_impl(self):
        t, y = self.t, self.y
        min_step = 10 * np.abs(np.nextafter(t, np.inf) - t)
        h_abs = min(self.h_abs, self.max_step)
        rejected = False
        expo = 1.0 / 8.0 - 0.2 * self.BETA
        while True:
            if h_abs < min_step:
                return False, self.TOO_SMALL_STEP
            t_new = min(t + h_abs, self.t_bound)
            h = t_new - t
            y_new, f_new = rk_step(self.fun, t, y, self.f, h, self.A, self.B, self.C, self.K)
            scale = self.atol + np.maximum(np.abs(y), np.abs(y_new)) * self.rtol
            err = self._estimate_error_norm(self.K, h, scale)
            if err < 1:
                factor = 10.0 if err == 0 else min(
                    10.0, 0.9 * err ** -expo * self.err_old ** self.BETA)
                if rejected:
                    factor = min(1.0, factor)
                h_abs = h_abs * factor
                self.err_old = max(err, 1e-4)
                self.n_accepted += 1
                break
            h_abs *= max(0.2, 0.9 * err ** (-1.0 / 8.0))
            rejected = True
            self.n_rejected += 1
        self.h_previous, self.y_old = h, y
        self.t, self.y, self.h_abs, self.f = t_new, y_new, h_abs, f_new
        return True, None


def _fixed_continuous():
    """The fixed-time law integrated in continuous time, whatever the default of the day."""
    return _fixed(**_continuous())


@pytest.mark.parametrize(("rtol", "atol", "x0"), [(1e-6, 1e-9, "rest_at_zero"),
                                                (1e-9, 1e-12, "rest_at_zero"),
                                                (1e-9, 1e-12, "on_reference")])
def test_dop853_compiled_counts_equal_an_independent_step_control(rtol, atol, x0):
    """The compiled DOP853 (Hairer norm) on the paper's fixed-time loop over [0, 0.9] s (no
    break point inside) makes exactly as many right-hand-side evaluations as scipy's DOP853
    with Hairer's PI step control (:class:`_HairerPIDOP853`) on the same closed-loop
    right-hand side (the numpy one) and output grid.
    The dense output on the 10 ms grid equals to 1e-11 (same steps), so a change of the
    step sequence that leaves the count alone still fails.
    Mutations killed: the accepted-step exponent ``err^-0.117`` -> ``err^-0.2`` (count, tight
    tolerance); the rejected-step exponent ``err^-0.125`` -> ``err^-0.2`` (dense output,
    loose tolerance: one rejection); the initial-step exponent ``1/8`` -> ``1/9``
    (``on_reference``: there the first step is ``(0.01/max(d1, d2))^(1/8)``, not ``100 h0``)."""
    from scipy.integrate import solve_ivp

    from flexjoint.simulation.problem import SolverOptions, build_problem

    ctrl = _fixed_continuous()
    t_span, dt = (0.0, 0.9), 0.01
    run = simulate(P, ctrl, REF, t_span, dt=dt, solver="dop853-compiled", rtol=rtol,
                   atol=atol, options={"error_norm": "hairer"}, initial_condition=x0)
    assert run.success
    n_compiled = run.metadata["integrator_stats"]["n_rhs_evaluations"]

    opts = SolverOptions.from_mapping(None, dt=dt)
    problem = build_problem(P, ctrl, REF, t_span, initial_condition=x0, options=opts)
    shape = problem.y0.shape

    def fun(t, y5):
        # the kernels' documented state (eta, eta', theta, theta', z): z is the finite-time
        # law's integral state, constant for the fixed-time law, and counts in the norm
        y = y5[:4].reshape(shape)
        return np.append(problem.rhs(t, y, problem.reference(t), 0.0).ravel(), 0.0)

    sol = solve_ivp(fun, t_span, np.append(problem.y0.ravel(), 0.0), method=_HairerPIDOP853,
                    t_eval=problem.save_times()[1:], rtol=rtol, atol=atol)   # t0: y0
    assert sol.success
    # the same steps give the same dense output up to the rounding of the two right-hand
    # sides (measured 5e-14); another step sequence differs by its local errors (~rtol)
    np.testing.assert_allclose(run.x[1:], sol.y[:4].T.reshape(run.x[1:].shape), rtol=0,
                               atol=1e-11)
    assert n_compiled == sol.nfev, (n_compiled, sol.nfev)


# ---------------------------------------------------------------------------------------------
# (c) the per-run metrics against closed forms
# ---------------------------------------------------------------------------------------------
def test_iae_is_the_trapezoidal_integral_on_an_uneven_grid():
    """``iae`` of a piecewise-linear |e1| is exact under the trapezoidal rule: on the grid
    (0, 0.1, 0.5, 0.6) s with e1 = 1 - t (no sign change) the integral is
    ∫_0^0.6 (1 - t) dt = 0.6 - 0.18 = 0.42 rad·s, and per batch column.
    Mutation killed: a right Riemann sum ``Σ |e1[k+1]| dt_k`` (0.33), which the rest of the
    suite let through."""
    from flexjoint.analysis.metrics import iae

    t = np.array([0.0, 0.1, 0.5, 0.6])
    e1 = 1.0 - t
    assert iae(t, e1) == pytest.approx(0.42, rel=0, abs=1e-15)
    both = np.stack([e1, -2.0 * e1], axis=-1)          # |.| and a batch axis
    np.testing.assert_allclose(iae(t, both), [0.42, 0.84], rtol=0, atol=1e-15)
