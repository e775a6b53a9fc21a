"""Compiled kernels (flexjoint._compiled) against the readable numpy reference and scipy.

Correctness only (never timing): the compiled right-hand side equals the numpy controller +
plant, the compiled RK4 equals the numpy RK4 backend on the same grid, the adaptive
compiled solver matches a tight scipy reference, and failures raise the documented error.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from flexjoint._compiled import closed_loop as K
from flexjoint._compiled import pso as KP
from flexjoint.control.finite_time import FiniteTimeNTSMC
from flexjoint.control.fixed_time import FixedTimeNTSMC
from flexjoint.errors import InvalidParameterError, SimulationDivergedError
from flexjoint.models.disturbance import Disturbance
from flexjoint.models.params import JointParams
from flexjoint.models.plant import dynamics
from flexjoint.simulation import simulate
from flexjoint.simulation.backends.compiled import (
    pack_controller,
    pack_disturbance,
    pack_plant,
    pack_reference,
)
from flexjoint.testing import continuous
from flexjoint.trajectories import HOTP, Cubic

# These tests check the continuous-time loop and its integrators: the controllers are the
# continuous idealisation (sample_time=0). The sampled default (2 kHz, zero-order hold) is
# tested in tests/test_simulate_sampling.py.
FixedTimeNTSMC = continuous(FixedTimeNTSMC)
FiniteTimeNTSMC = continuous(FiniteTimeNTSMC)


P = JointParams.paper()
REF = HOTP(4.2146e-3, 2.928, math.radians(15.0), math.radians(45.0))


def _fixed(**kw):
    with warnings.catch_warnings():       # the paper's xi = 0.55 is outside (0, 1/e)
        warnings.simplefilter("ignore")
        return FixedTimeNTSMC(**kw)


CONTROLLERS = {"fixed": _fixed(), "fixed_literal": _fixed(fe1="literal", T_s=2.0),
               "finite": FiniteTimeNTSMC()}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(CONTROLLERS))
@pytest.mark.parametrize("gravity", [False, True])
def test_rhs_matches_numpy_controller_and_plant(name, gravity):
    """closed_loop_rhs == Controller.evaluate + plant.dynamics at random states, with a
    disturbance and a controller model different from the plant."""
    ctrl = CONTROLLERS[name]
    plant = JointParams(K=100.0, J_m=11.0, J_l=7.0, Mgl=12.0)
    model = P
    dist = Disturbance(step_amplitude=2.0, step_time=1.0, sin_amplitudes=[0.5, 0.3],
                       sin_frequencies=[3.0, 7.0], sin_phases=[0.1, 1.0])
    darr, st = pack_disturbance(dist)
    g = model.Mgl / model.K if gravity else 0.0
    refc, refs = pack_reference(REF, gravity_g=g)
    gains = pack_controller(ctrl)
    pk = pack_plant(plant, model)
    rng = np.random.default_rng(5)
    dy = np.empty(5)
    worst = 0.0
    for _ in range(300):
        t = rng.uniform(-0.5, 5.0)
        y = np.concatenate([rng.normal(0.0, 0.6, 4), rng.normal(0.0, 0.3, 1)])
        if rng.random() < 0.1:
            y[2] = REF(np.array(min(max(t, 0.0), REF.t_f)))  # e1 = 0 exactly (if no gravity)
        tau, s, e1, e2 = K.closed_loop_rhs(t, y, dy, pk, refc, refs, gains, darr, t >= st)
        r = REF.evaluate(np.array(t), order=2)
        if gravity:
            pr, v, a = r
            r = np.array([pr + g * np.sin(pr), v * (1 + g * np.cos(pr)),
                          a * (1 + g * np.cos(pr)) - g * np.sin(pr) * v * v])
        out = ctrl.evaluate_state(t, y[:4], r, y[4:4 + ctrl.n_states], model=model)
        tau_ref = -model.J_m * float(out.u)
        d = float(dist(t))
        dx = dynamics(t, y[:4], tau_ref, plant, d)
        scale = 1.0 + abs(tau_ref)
        worst = max(worst, abs(tau - tau_ref) / scale)
        assert tau == pytest.approx(tau_ref, abs=1e-11 * scale)
        assert s == pytest.approx(float(out.s), abs=1e-12 * (1 + abs(s)))
        assert e1 == pytest.approx(r[0] - y[2], abs=1e-15)
        assert e2 == pytest.approx(r[1] - y[3], abs=1e-15)
        np.testing.assert_allclose(dy[:4], dx, rtol=0, atol=1e-11 * (1 + np.abs(dx).max()))
        if ctrl.n_states:
            assert dy[4] == pytest.approx(float(out.z_dot[0]), abs=1e-11 * (1 + abs(dy[4])))
        else:
            assert dy[4] == 0.0
    assert worst < 1e-11


@pytest.mark.slow
def test_rk4_compiled_equals_numpy_rk4_fixed_time():
    """Same grid, same stage times: the whole run agrees to <= 1e-10."""
    ctrl = CONTROLLERS["fixed"]
    dist = Disturbance(step_amplitude=1.5, step_time=1.2, sin_amplitudes=[0.4],
                       sin_frequencies=[5.0])
    a = simulate(P, ctrl, REF, dt=1e-3, solver="rk4", disturbance=dist,
                 feedforward="static")
    b = simulate(P, ctrl, REF, dt=1e-3, solver="rk4-compiled", disturbance=dist,
                 feedforward="static")
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_allclose(b.x, a.x, rtol=0, atol=1e-10)
    np.testing.assert_allclose(b.e1, a.e1, rtol=0, atol=1e-10)
    np.testing.assert_allclose(b.s, a.s, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.tau, a.tau, rtol=0, atol=1e-8)


@pytest.mark.slow
def test_rk4_compiled_equals_numpy_rk4_finite_time():
    """Finite-time loop on the same grid: <= 1e-10 up to 3.5 s, e1 <= 1e-10 over the whole run.

    The compiled plan uses the very operations of the numpy trajectory, and on this machine the
    runs agree bit for bit. The tolerances after ~4 s allow for a 1-ulp difference between
    numpy's and libm's pow/tanh on another machine: there the discrete loop (non-Lipschitz
    sig(e1)^0.2, sig(e2)^0.3 near 0) magnifies a 1e-15 perturbation of the initial state to
    ~4e-8 (dt = 1e-3) or ~4e-6 (dt = 1e-4) in the rates by t = 5 s.
    """
    ctrl = CONTROLLERS["finite"]
    for dt in (1e-3, 2e-4):
        a = simulate(P, ctrl, REF, dt=dt, solver="rk4", save_every=10)
        b = simulate(P, ctrl, REF, dt=dt, solver="rk4-compiled", save_every=10)
        early = a.t <= 3.5
        np.testing.assert_allclose(b.x[early], a.x[early], rtol=0, atol=1e-10)
        np.testing.assert_allclose(b.z[early], a.z[early], rtol=0, atol=1e-10)
        np.testing.assert_allclose(b.u[early], a.u[early], rtol=0, atol=1e-8)
        if dt == 1e-3:
            np.testing.assert_allclose(b.e1, a.e1, rtol=0, atol=1e-10)
            np.testing.assert_allclose(b.x, a.x, rtol=0, atol=1e-6)


def test_rk4_compiled_fourth_order():
    """Halving dt divides the error (vs a fine run) by ~16 on the smooth fixed-time loop
    (before s reaches 0 in finite time, where |s|^0.9 is not smooth)."""
    ctrl = _fixed(T_s=2.0)
    span = (0.0, 0.4)
    fine = simulate(P, ctrl, REF, t_span=span, dt=1e-4, solver="rk4-compiled")
    errs = []
    for dt in (1e-2, 5e-3):
        r = simulate(P, ctrl, REF, t_span=span, dt=dt, solver="rk4-compiled")
        errs.append(abs(r.x[-1, 0] - fine.x[-1, 0]))
    order = math.log2(errs[0] / errs[1])
    assert 3.3 < order < 4.7, (errs, order)


@pytest.mark.slow
@pytest.mark.parametrize("method", ["dopri-compiled", "dop853-compiled"])
@pytest.mark.parametrize("dist", [None, Disturbance(step_amplitude=3.0, step_time=1.5,
                                                    sin_amplitudes=[0.5],
                                                    sin_frequencies=[4.0])])
def test_dopri_compiled_matches_tight_scipy(dist, method):
    """Adaptive compiled solver (rtol 1e-10) vs scipy DOP853 at rtol 1e-12: e1 <= 1e-8 rad.

    With a disturbance step the solver must step exactly onto t = 1.5 s (break point)."""
    ctrl = CONTROLLERS["fixed"]
    kw = dict(t_span=(0.0, 5.0), dt=1e-2, disturbance=dist)
    ref = simulate(P, ctrl, REF, solver="scipy", rtol=1e-12, atol=1e-14, **kw)
    got = simulate(P, ctrl, REF, solver=method, rtol=1e-10, atol=1e-12, **kw)
    np.testing.assert_allclose(got.e1, ref.e1, rtol=0, atol=1e-8)
    # angles and rates (the scipy reference does not stop at the disturbance step, so its
    # own rate error there is ~1e-8)
    np.testing.assert_allclose(got.x, ref.x, rtol=0, atol=3e-8)
    # the error shrinks with the tolerance (the solver really controls it)
    loose = simulate(P, ctrl, REF, solver=method, rtol=1e-6, atol=1e-8, **kw)
    assert np.abs(loose.e1 - ref.e1).max() > 10 * np.abs(got.e1 - ref.e1).max()


@pytest.mark.parametrize("method", ["dopri-compiled", "dop853-compiled"])
def test_dopri_dense_output_between_steps_matches_step_values(method):
    """Output on a fine grid (dense output) equals the solution of a coarse grid run."""
    ctrl = CONTROLLERS["fixed"]
    a = simulate(P, ctrl, REF, dt=1e-3, solver=method)
    b = simulate(P, ctrl, REF, dt=1e-1, solver=method)
    np.testing.assert_allclose(a.x[::100], b.x, rtol=0, atol=1e-9)


def test_divergence_is_reported_with_time_and_quantity():
    ctrl = CONTROLLERS["fixed"]
    for method in ("rk4-compiled", "dopri-compiled", "dop853-compiled"):
        with pytest.raises(SimulationDivergedError, match="exceeded the divergence bound") as ei:
            simulate(P, ctrl, REF, dt=1e-3, solver=method, max_abs_state=0.5)
        assert ei.value.quantity in ("eta", "theta", "theta_dot", "eta_dot")
        assert 0.0 < ei.value.time < 5.0
        assert "reduce dt" in str(ei.value)


def test_step_budget_failure_names_the_fix():
    with pytest.raises(SimulationDivergedError, match="rk4-compiled"):
        simulate(P, CONTROLLERS["finite"], REF, solver="dopri-compiled",
                 options={"max_steps": 50})


def test_unsupported_inputs_name_the_numpy_backend():
    from flexjoint.control.base import Controller

    class Dummy(Controller):
        sample_time = 0.0                           # the continuous loop

        def _law(self, t, e1, e2, phi, z):
            return 0.0 * e1, np.zeros((*np.shape(e1), 0)), {"s": 0.0 * e1}

    with pytest.raises(InvalidParameterError, match="solver='rk4'"):
        simulate(P, Dummy(), REF, dt=1e-2, solver="rk4-compiled")
    with pytest.raises(InvalidParameterError, match="PolynomialTrajectory"):
        pack_reference(object())  # type: ignore[arg-type]
    # the cubic (a polynomial) is supported
    simulate(P, CONTROLLERS["fixed"], Cubic(3.0, 0.0, 0.5), dt=1e-2, solver="dopri-compiled")


def test_compiled_hotp_residual_equals_closed_form():
    from flexjoint.analysis.vibration import hotp_residual

    v0, v1, ser = KP.hotp_residual_tables()
    rng = np.random.default_rng(0)
    eps6 = rng.uniform(-2.0, 2.0, 3000)
    t_f = np.concatenate([rng.uniform(0.01, 0.6, 1000), rng.uniform(0.6, 8.0, 2000)])
    got = np.array([KP.hotp_residual_scalar(e, P.omega * t, v0, v1, ser)
                    for e, t in zip(eps6, t_f, strict=True)])
    np.testing.assert_allclose(got, hotp_residual(eps6, t_f, P.omega), rtol=0, atol=1e-13)
    # an exact zero of the quintic residual (independent closed form: t_f = 2 j_{2,n}/ω)
    from flexjoint.analysis.vibration import quintic_zero_times

    tz = quintic_zero_times(P.omega, 5.0)[0]
    assert KP.hotp_residual_scalar(0.0, P.omega * tz, v0, v1, ser) < 1e-9


@pytest.mark.parametrize("seed", [7, 11])
def test_compiled_pso_follows_the_numpy_pso_step_for_step(seed):
    """Same random stream, same update order: the same swarm path as optimize_hotp."""
    from flexjoint.optimize import optimize_hotp

    ref = optimize_hotp(P, n_particles=30, iterations=60, rng=seed, backend="numpy")
    got = KP.pso_hotp_compiled(np.random.default_rng(seed), P.omega, n_particles=30,
                              iterations=60)
    np.testing.assert_allclose(got["best_position_history"], ref.pso.best_position_history,
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(got["history"], ref.history, rtol=0, atol=1e-13)
    assert got["t_f"] == pytest.approx(ref.t_f, abs=1e-12)


@pytest.mark.parametrize(("seed", "kw"), [
    (3, {}),                                               # the paper's settings (50 x 100)
    (5, {"eps6_bounds": (0.2, 1.0), "tf_bounds": (1.0, 2.0), "iterations": 40}),
    (9, {"n_particles": 7, "iterations": 25, "w_start": 0.9, "w_end": 0.3, "c1": 1.5,
         "c2": 2.5, "v_max_fraction": 0.5}),
])
def test_optimize_hotp_default_backend_equals_numpy_path(seed, kw):
    """optimize_hotp runs the compiled kernel by default: same optimum, history, record."""
    from flexjoint.optimize import optimize_hotp

    ref = optimize_hotp(P, rng=seed, backend="numpy", **kw)
    got = optimize_hotp(P, rng=seed, **kw)
    np.testing.assert_allclose(got.pso.best_position_history, ref.pso.best_position_history,
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(got.history, ref.history, rtol=0, atol=1e-13)
    assert abs(got.t_f - ref.t_f) <= 1e-12 and abs(got.eps6 - ref.eps6) <= 1e-12
    a, b = got.to_dict(), ref.to_dict()
    assert a.keys() == b.keys() and a["seed"] == b["seed"] == seed
    assert a["evaluations"] == b["evaluations"]
    assert got.pso.options == ref.pso.options
    np.testing.assert_array_equal(got.pso.bounds, ref.pso.bounds)
    # independent check of the reported cost: the closed-form residual at the optimum
    from flexjoint.analysis.vibration import hotp_residual

    assert abs(got.residual_normalized - float(hotp_residual(got.eps6, got.t_f, P.omega))) \
        <= 1e-13


def test_optimize_hotp_compiled_generator_and_record_positions():
    """A Generator is consumed as by the numpy path; record_positions uses the numpy path."""
    from flexjoint.optimize import optimize_hotp

    g1, g2 = np.random.default_rng(4), np.random.default_rng(4)
    a = optimize_hotp(P, n_particles=10, iterations=12, rng=g1)
    b = optimize_hotp(P, n_particles=10, iterations=12, rng=g2, backend="numpy")
    assert a.pso.seed is None and abs(a.t_f - b.t_f) <= 1e-12
    assert g1.random() == g2.random()          # both generators advanced by the same draws
    c = optimize_hotp(P, n_particles=10, iterations=12, rng=4, record_positions=True)
    assert c.pso.positions.shape == (13, 10, 2)
    assert abs(c.t_f - optimize_hotp(P, n_particles=10, iterations=12, rng=4).t_f) <= 1e-12


@pytest.mark.parametrize(("kw", "match"), [
    ({"backend": "numba"}, "backend must be one of"),
    ({"seed": 1}, "did you mean 'rng'"),
    ({"n_particle": 5}, "did you mean 'n_particles'"),
    ({"record_positions": "yes"}, "record_positions must be True or False"),
    ({"iterations": 0}, "iterations"),
    ({"c1": -1.0}, "c1"),
    ({"eps6_bounds": (-1e308, 1e308)}, "not finite"),      # span overflows: inf/NaN, loud
    ({"tf_bounds": (0.01, 1e308)}, "not finite"),          # residual NaN at huge ω t_f
])
def test_optimize_hotp_rejects_bad_options(kw, match):
    from flexjoint.errors import FlexjointError
    from flexjoint.optimize import optimize_hotp

    with pytest.raises(FlexjointError, match=match):
        optimize_hotp(P, iterations=kw.pop("iterations", 2), **kw)


@pytest.mark.parametrize("method", ["rk4-compiled", "dop853-compiled"])
def test_simulate_backend_batched_controllers_equal_single(method):
    """simulate() with a sequence of controllers runs the parallel kernel; each member equals
    its own run and the numpy result layout (N, B, ...) is kept."""
    ctrls = [_fixed(T_s=1.0), _fixed(T_s=2.0, alpha=0.7)]
    x0 = np.array([[0.0, 0.0, 0.0, 0.0], [0.1, 0.0, 0.05, 0.0]])
    res = simulate(P, ctrls, REF, dt=1e-2, solver=method, x0=x0)
    assert res.x.shape == (res.t.size, 2, 4)
    for i, c in enumerate(ctrls):
        one = simulate(P, c, REF, dt=1e-2, solver=method, x0=x0[i])
        np.testing.assert_allclose(res[i].x, one.x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(res[i].u, one.u, rtol=0, atol=1e-9)


@pytest.mark.slow
def test_rk4_zoh_compiled_equals_numpy_rk4_zoh():
    """Sampled controller (zero-order hold): fixed-time loop over the whole run, finite-time
    loop up to 3.5 s (its discrete chattering after ~4 s magnifies rounding differences)."""
    dist = Disturbance(step_amplitude=1.5, step_time=1.2, sin_amplitudes=[0.4],
                       sin_frequencies=[5.0])
    for name, t_ok in (("fixed", 5.0), ("finite", 3.5)):
        ctrl = CONTROLLERS[name]
        held = ctrl.with_sample_time(1e-3)              # the controller sampled every dt
        a = simulate(P, held, REF, dt=1e-3, solver="rk4-zoh", disturbance=dist)
        b = simulate(P, held, REF, dt=1e-3, solver="rk4-zoh-compiled", disturbance=dist)
        ok = a.t <= t_ok
        np.testing.assert_allclose(b.x[ok], a.x[ok], rtol=0, atol=1e-10)
        np.testing.assert_allclose(b.z[ok], a.z[ok], rtol=0, atol=1e-10)
        np.testing.assert_allclose(b.u[ok], a.u[ok], rtol=0, atol=1e-8)
        # and the hold really differs from the continuous-time loop
        c = simulate(P, ctrl, REF, dt=1e-3, solver="rk4-compiled", disturbance=dist)
        assert np.abs(c.x[ok] - b.x[ok]).max() > 1e-9


def test_vendored_dop853_tableau_equals_scipys_bit_for_bit():
    """The kernels' DOP853 coefficients (vendored) are SciPy's, bit for bit."""
    from scipy.integrate._ivp import dop853_coefficients as scipy_d853

    from flexjoint._compiled import dop853_tableau as ours

    for name in ("A", "B", "C", "D", "E3", "E5"):
        np.testing.assert_array_equal(getattr(ours, name), getattr(scipy_d853, name))
    assert (ours.N_STAGES, ours.N_STAGES_EXTENDED, ours.INTERPOLATOR_POWER) == (
        scipy_d853.N_STAGES, scipy_d853.N_STAGES_EXTENDED, scipy_d853.INTERPOLATOR_POWER)


@pytest.mark.slow
def test_dop853_error_norm_equals_scipys_on_random_stages():
    """The kernel's DOP853 error norm is scipy's ``DOP853._estimate_error_norm`` (called on the
    same stages, same scale) to rounding: a changed weight (e.g. 0.01 -> 0.1) fails here."""
    from types import SimpleNamespace

    from scipy.integrate._ivp.rk import DOP853

    rng = np.random.default_rng(5)
    fake = SimpleNamespace(E5=DOP853.E5, E3=DOP853.E3)
    for _ in range(50):
        n = 5
        kk = rng.normal(size=(16, n)) * 10.0 ** rng.uniform(-3, 3, size=(16, 1))
        y = rng.normal(size=n)
        y_new = y + 1e-3 * rng.normal(size=n)
        h = 10.0 ** rng.uniform(-5, -1)
        rtol, atol = 10.0 ** rng.uniform(-12, -4), 10.0 ** rng.uniform(-14, -6)
        scale = atol + np.maximum(np.abs(y), np.abs(y_new)) * rtol
        want = DOP853._estimate_error_norm(fake, kk[:13], h, scale)
        got = K.dop853_error_norm(kk, y, y_new, h, rtol, atol)
        assert got == pytest.approx(want, rel=1e-12)


def test_dopri5_error_norm_equals_scipys_rms_norm():
    """The kernel's RK45 error norm is scipy's RMS norm of the scaled error."""
    from scipy.integrate._ivp.common import norm

    rng = np.random.default_rng(6)
    for _ in range(50):
        err = rng.normal(size=5) * 1e-6
        y = rng.normal(size=5)
        y_new = y + 1e-3 * rng.normal(size=5)
        rtol, atol = 1e-9, 1e-11
        scale = atol + np.maximum(np.abs(y), np.abs(y_new)) * rtol
        assert K._rms_scaled(err, y, y_new, rtol, atol) == pytest.approx(
            norm(err / scale), rel=1e-13)
