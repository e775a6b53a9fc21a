"""Tests that kill the survivors of the mutation trial (tools/mutation_trial.py, docs/testing.md).

Each test names the mutant it kills; each compares against an independent reference (the
other backend's implementation of the same rule, a mirror symmetry, a closed form), not a
number copied from the code.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import flexjoint as fj
from flexjoint.errors import DoubtfulSettingWarning, SimulationDivergedError
from flexjoint.simulation import simulate

P = fj.JointParams.paper()


def _fixed():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        return fj.FixedTimeNTSMC(sample_time=0.0)


def _failure(solver, goal_deg, bound):
    ref = fj.HOTP(4.2146e-3, 1.0, 0.0, math.radians(goal_deg))
    with pytest.raises(SimulationDivergedError) as info:
        simulate(P, _fixed(), ref, (0.0, 1.5), dt=1e-3, solver=solver, max_abs_state=bound)
    return info.value


@pytest.mark.parametrize("goal_deg", [45.0, -45.0])
def test_compiled_state_bound_is_on_the_magnitude_like_the_numpy_guard(goal_deg):
    """A move to ±45° with ``max_abs_state`` 0.5 rad: the angles pass the bound on the way,
    upwards or downwards. The compiled RK4 stops where the numpy RK4 (its own guard,
    ``|y| > max_abs_state``) stops, and the two directions stop at the same time (mirror
    symmetry of the plant and the law: ``sin`` and the signed powers are odd).
    Mutant killed: ``cl-check-abs`` (the compiled guard ``v > bound`` without ``abs``: a
    state running negative is never out of bound)."""
    numpy_err = _failure("rk4", goal_deg, 0.5)
    compiled = _failure("rk4-compiled", goal_deg, 0.5)
    assert numpy_err.time is not None
    assert compiled.time == pytest.approx(numpy_err.time, abs=1.5e-3)
    mirror = _failure("rk4-compiled", -goal_deg, 0.5)
    assert compiled.time == pytest.approx(mirror.time, abs=1e-12)
    assert np.isfinite(compiled.time) and 0.0 < compiled.time < 1.5


# ---------------------------------------------------------------------------------------------
# a NaN entering the state is named (state and time) by every backend that runs a Python law
# ---------------------------------------------------------------------------------------------
class _NaNLate(fj.FixedTimeNTSMC):
    """The paper's law whose control is NaN for ``t > 0.0505 s`` (nowhere else)."""

    def law(self, t, e1, e2, phi, z):
        u, zd, sig = super().law(t, e1, e2, phi, z)
        late = np.asarray(np.asarray(t) > 0.0505)
        late = late.reshape(late.shape + (1,) * (np.ndim(u) - late.ndim))
        return np.where(late, np.nan, u), zd, sig


@pytest.mark.parametrize(("solver", "sample_time"), [("rk4", 0.0), ("scipy", 0.0),
                                                     ("auto", 0.0), ("rk4-zoh", 1e-3),
                                                     ("auto", 1e-3)])
def test_every_python_law_backend_names_the_non_finite_state_and_its_time(solver, sample_time):
    """The control turns NaN just after 0.0505 s: whatever the backend (fixed step, sampled,
    scipy's adaptive one, the auto policy), the run stops with an error that says
    ``non-finite``, names a state of the model and a time between 0.0505 s and the next
    step (after the next sample's step when sampled; 1 ms here), not later with a
    misleading bound or step-size message.
    (The compiled kernels run only the built-in laws, finite for a finite state: there a
    runaway passes the finite ``max_abs_state`` first and is named as out of bound.)
    Mutant killed: ``np-guard-nan`` (the numpy guard returning when ``not max|y| > lim``)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        law = _NaNLate(sample_time=sample_time)
    ref = fj.HOTP(4.2146e-3, 2.928, math.radians(5), math.radians(45))
    with pytest.raises(SimulationDivergedError) as info:
        simulate(P, law, ref, (0.0, 0.2), dt=1e-3, solver=solver, max_abs_state=1e6)
    err = info.value
    msg = str(err)
    assert "non-finite" in msg, msg
    assert err.quantity in ("eta", "eta_dot", "theta", "theta_dot"), (err.quantity, msg)
    assert err.quantity in msg and f"t={err.time:.6g} s" in msg
    # continuous law: the RK4 step (or scipy's) over 0.0505 s; sampled at 1 kHz: the sample
    # at 0.051 s holds the NaN torque over the next step, so the state is NaN at 0.052 s
    # (scipy's own steps: the one over 0.0505 s, its max_step 1 ms)
    last = 0.052 if sample_time else (0.0505 + 1e-3 if solver == "scipy" else 0.051)
    assert 0.0505 < err.time <= last + 1e-9, err.time


# ---------------------------------------------------------------------------------------------
# the finite-time law's exponents belong to their errors (eq. 59), by homogeneity
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("lam", [0.5, 4.0])
def test_finite_time_integral_rate_is_homogeneous_of_degree_alpha1_in_e1_and_alpha2_in_e2(lam):
    """``ż = q1 sig(e1)^{α1} + q2 sig(e2)^{α2}``: with ``e2 = 0`` scaling ``e1`` by λ scales
    ``ż`` by ``λ^{α1}``; with ``e1 = 0`` scaling ``e2`` scales it by ``λ^{α2}`` (α1 = 0.2 and
    α2 = 0.7 apart, so each exponent is identified), and ``ż`` is odd in each error.
    Mutant killed: ``fin-alpha-swap`` (``sig(e1)^{α2}``, ``sig(e2)^{α1}``), which the
    simulations let through (the defaults α1 = 0.2, α2 = 0.3 are close)."""
    law = fj.FiniteTimeNTSMC(alpha1=0.2, alpha2=0.7, sample_time=0.0)
    z = np.zeros((1,))

    def zdot(e1, e2):
        _u, zd, _sig = law.law(0.0, np.array(e1), np.array(e2), np.array(0.0), z)
        return float(np.asarray(zd).ravel()[0])

    for e in (0.03, 0.8):
        assert zdot(lam * e, 0.0) / zdot(e, 0.0) == pytest.approx(lam ** 0.2, rel=1e-12)
        assert zdot(0.0, lam * e) / zdot(0.0, e) == pytest.approx(lam ** 0.7, rel=1e-12)
        assert zdot(-e, 0.0) == pytest.approx(-zdot(e, 0.0), rel=1e-14)
        assert zdot(0.0, -e) == pytest.approx(-zdot(0.0, e), rel=1e-14)


# ---------------------------------------------------------------------------------------------
# the per-run metrics of a negative error (simulation/reduce.py)
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_convergence_time_of_a_decaying_error_of_either_sign(sign):
    """``e1 = ±e^{−t}`` on a 10 ms grid, tol 0.01 rad: ``|e1| < tol`` from ``t = ln 100``
    on, so the convergence time is the first grid point after ln 100 = 4.605 s (4.61 s),
    whatever the sign; the peak torque of ``τ = ±3 e^{−t}`` is 3 N·m either way.
    Mutants killed: ``red-settle-abs`` (``above = y >= tol``: a negative error is never
    above the tolerance, convergence time t0) and ``red-peak-abs``."""
    from flexjoint.simulation.reduce import metrics_from_histories

    t = np.linspace(0.0, 10.0, 1001)
    e1 = sign * np.exp(-t)
    expect = math.ceil(math.log(100.0) / 0.01) * 0.01
    m = metrics_from_histories(t, np.zeros((t.size, 1)), e1[:, None], 3.0 * e1[:, None],
                               8.0, 0.01)
    assert float(m["convergence_time_s"]) == pytest.approx(expect, abs=1e-9)
    assert float(m["peak_torque_Nm"]) == pytest.approx(3.0, rel=1e-12)
    assert float(m["max_error_rad"]) == pytest.approx(1.0, rel=1e-12)


# ---------------------------------------------------------------------------------------------
# the divergence envelope is π rad of link error (simulation/driver.py)
# ---------------------------------------------------------------------------------------------
class _Push(fj.FixedTimeNTSMC):
    """A constant control input ``u = −50 rad/s²`` (the motor spins up, the link follows):
    the link error grows smoothly through π and 2π within the run."""

    def law(self, t, e1, e2, phi, z):
        u, zd, sig = super().law(t, e1, e2, phi, z)
        return np.full_like(np.asarray(u, dtype=float), -50.0), zd, sig


def test_the_run_is_diverged_where_the_link_error_first_exceeds_pi():
    """The driver flags the run at the first saved time where the link error ``|q − q_d|``
    or the deflection ``|q − θ|`` exceeds π rad (plus its value at t0), found here on the
    raw RK4 history of the same problem (the numpy backend called directly, no envelope)
    with the plan as ``q_d``; the message names the quantity that left first.
    Mutant killed: ``drv-envelope`` (2π instead of π: the run is flagged later), which the
    fast tier let through (only the slow divergence tests caught it)."""
    from flexjoint.simulation.backends.numpy_fixed import rk4
    from flexjoint.simulation.problem import SolverOptions, build_problem

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        ctrl = _Push(sample_time=0.0)
    ref = fj.HOTP(0.0, 0.5, 0.0, math.radians(5))
    t_span, dt = (0.0, 1.0), 1e-3
    run = simulate(P, ctrl, ref, t_span, dt=dt, solver="rk4", on_failure="flag",
                   max_abs_state=1e6)
    assert not run.success and "π rad" in run.message, run.message

    problem = build_problem(P, ctrl, ref, t_span,
                            options=SolverOptions.from_mapping(None, dt=dt))
    t, y, _info = rk4(problem)
    err = np.abs(y[:, 0] - ref(t))
    defl = np.abs(y[:, 0] - y[:, 2])
    out_err, out_defl = err > math.pi + err[0], defl > math.pi + defl[0]
    assert out_err.any() and out_defl.any() and err.max() > 2 * math.pi + err[0]
    first_err, first_defl = int(np.argmax(out_err)), int(np.argmax(out_defl))
    first = min(first_err, first_defl)
    assert first > 0
    assert ("deflection" if first_defl < first_err else "link error") in run.message
    x = np.asarray(run.x)
    assert np.all(np.isfinite(x[:first])) and np.all(np.isnan(x[first:])), first
    assert f"t={t[first]:.4g}" in run.message or f"{t[first]:.4g} s" in run.message, \
        (t[first], run.message)


# ---------------------------------------------------------------------------------------------
# the auto policy falls back on a step-size underflow as on an exhausted step budget
# ---------------------------------------------------------------------------------------------
def test_auto_falls_back_when_the_adaptive_step_underflows():
    """At ``rtol = 1e-15`` the DOP853 kernel cannot meet the tolerance and its step
    underflows at once (status STEP_UNDERFLOW, checked first: the premise); ``solver='auto'``
    then re-runs the problem with the fixed step and names it, and the re-run tracks (finite
    states, the motor on its plan at the end). (The max_steps collapse is tested in
    test_simulate_divergence.) Mutant killed: ``drv-underflow`` (only MAX_STEPS counted as a
    collapse: the underflow is raised as a failure)."""
    from flexjoint.simulation.result import Status

    ctrl = _fixed()
    ref = fj.HOTP(4.2146e-3, 2.928, math.radians(5), math.radians(45))
    kw = {"rtol": 1e-15, "atol": 1e-300}
    adaptive = simulate(P, ctrl, ref, (0.0, 0.3), solver="dop853-compiled",
                        on_failure="flag", **kw)
    assert int(np.asarray(adaptive.status)) == int(Status.STEP_UNDERFLOW), adaptive.message
    auto = simulate(P, ctrl, ref, (0.0, 0.3), solver="auto", **kw)
    assert auto.success and auto.fallback is not None, auto.message
    assert "re-run with rk4-compiled" in auto.fallback and "fallback:" in auto.message
    assert auto.metadata["integrator"] == "rk4-compiled"
    x = np.asarray(auto.x)
    assert np.all(np.isfinite(x))
    assert abs(float(ref(0.3)) - x[-1, 2]) < 0.05          # theta near the plan at 0.3 s


# ---------------------------------------------------------------------------------------------
# the PSO's inertia schedule, read off the swarm's own motion
# ---------------------------------------------------------------------------------------------
def test_pso_inertia_decreases_linearly_from_w_start_to_w_end():
    """With ``c1 = c2 = 0`` a particle only coasts: each update multiplies its velocity by
    the inertia weight, so the ratio of successive displacements (from the recorded
    positions, away from the walls and the clamp) is the weight of that update. They must
    run linearly from ``w_start = 0.8`` at the first update to ``w_end = 0.4`` at the last
    (the paper's schedule, section 4.1). Mutant killed: ``pso-inertia-swap`` (the schedule
    reversed, 0.4 -> 0.8), which every optimisation test let through."""
    from flexjoint.optimize.pso import pso

    iters = 9
    res = pso(lambda x: np.sum(x * x, axis=1), [(-1e6, 1e6)] * 2, n_particles=8,
              iterations=iters, w_start=0.8, w_end=0.4, c1=0.0, c2=0.0,
              v_max_fraction=0.01, rng=3, record_positions=True)
    x = res.positions                                   # (iters + 1, n, d)
    step = np.diff(x, axis=0)                           # displacement of updates 1..iters
    inside = np.all(np.abs(x) < 0.99e6, axis=0)         # never at a wall
    assert inside.sum() >= 4
    ratio = step[1:, inside] / step[:-1, inside]        # weights of updates 2..iters
    expect = 0.8 + (0.4 - 0.8) * np.arange(iters) / (iters - 1)
    np.testing.assert_allclose(ratio, np.broadcast_to(expect[1:, None], ratio.shape),
                               rtol=1e-9)


# ---------------------------------------------------------------------------------------------
# the PSO's objective (the HOTP residual) against the simulated residual vibration
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("eps6", "t_f"), [(0.6, 2.0), (-0.7, 1.3), (4.0, 0.9)])
def test_hotp_residual_objective_equals_the_simulated_residual(eps6, t_f):
    """The closed-form residual per unit move that the PSO minimises,
    ``|F0(ω t_f) + ε6 F1(ω t_f)|``, equals the residual amplitude of the link oscillator
    ``η'' = ω² (r(t) − η)`` driven by the same HOTP plan, integrated by scipy (DOP853,
    rtol 1e-11) and measured after ``t_f`` as ``hypot(η − 1, η'/ω)``, for ε6 of either sign.
    (The trial's ``vib-eps6-sign``, ``|F0 − ε6 F1|``, is an equivalent mutant: the quintic
    part of ``p'`` is symmetric about ``t_f/2`` and the ε6 part antisymmetric, so
    ``Re(F0 conj F1) = 0`` and both signs give the same modulus; this test cannot kill it,
    and none can through the residual alone.)"""
    from flexjoint.analysis.vibration import hotp_residual, simulate_residual

    plan = fj.HOTP(eps6, t_f, 0.0, 1.0)
    sim = simulate_residual(plan, P, rtol=1e-11, atol=1e-13)
    closed = float(hotp_residual(eps6, t_f, P.omega))
    assert closed == pytest.approx(sim.normalized, rel=1e-6, abs=1e-9)


# ---------------------------------------------------------------------------------------------
# the claims' millimetres: arc length = angle × link length
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("rad", "length_m", "paper_mm", "verdict"),
                         [(1e-3, 0.5, 0.5, "reproduced"), (2e-4, 2.0, 0.4, "reproduced"),
                          (1e-3, 0.5, 5.0, "differs")])
def test_millimetre_claims_convert_the_link_angle_by_the_arc_length(rad, length_m, paper_mm,
                                                                    verdict):
    """A link-angle residual ``a`` [rad] at link length ``L`` [m] is the tip's arc
    ``a L`` (1 mrad at 0.5 m = 0.5 mm); the verdict compares that with the paper's
    millimetres (within its 50 %), and the texts print it.
    Mutant killed: ``claims-mm`` (× 100 instead of × 1000), which the claims tests of the
    fast tier let through (they run without a link length)."""
    from flexjoint.experiments.reproduction.claims import _mm, _mm_verdict
    from flexjoint.experiments.reproduction.config import ReproductionConfig

    cfg = ReproductionConfig(quick=True, link_length_m=length_m)
    got, text = _mm_verdict(cfg, rad, paper_mm)
    assert got == verdict, text
    mm = rad * length_m * 1e3
    assert f"{mm:.3g} mm" in text and f"{mm:.3g} mm" in _mm(cfg, rad)
