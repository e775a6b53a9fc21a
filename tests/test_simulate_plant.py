"""simulate() with a true plant different from the controller's model, per-run disturbances,
the state-dependent eq. 18 command, flagged failures and the "auto" backend (issues 3, 5, 6)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flexjoint import (
    HOTP,
    Disturbance,
    DoubtfulSettingWarning,
    FiniteTimeNTSMC,
    FixedTimeNTSMC,
    InvalidParameterError,
    JointParams,
    simulate,
)
from flexjoint.errors import UnknownKeywordError
from flexjoint.models.plant import dynamics
from flexjoint.testing import continuous
from flexjoint.trajectories.flatness import FlatnessTrajectory

# These tests check the continuous-time loop and its integrators: the controllers are the
# continuous idealisation (sample_time=0). The sampled default (2 kHz, zero-order hold) is
# tested in tests/test_simulate_sampling.py.
FixedTimeNTSMC = continuous(FixedTimeNTSMC)
FiniteTimeNTSMC = continuous(FiniteTimeNTSMC)


P = JointParams.paper()
D2R = math.pi / 180
REF = HOTP(4.2146e-3, 2.928, 15 * D2R, 45 * D2R)
PLANTS = (P.replace(K=0.85 * P.K, J_l=1.1 * P.J_l), P.replace(J_m=1.2 * P.J_m, Mgl=0.8 * P.Mgl),
          P.replace(K=1.15 * P.K, J_m=0.9 * P.J_m, J_l=0.95 * P.J_l, Mgl=1.2 * P.Mgl))
DISTS = (Disturbance.step(0.5, 1.0), Disturbance(sin_amplitudes=[0.3], sin_frequencies=[4.0],
                                                 sin_phases=[0.2]),
         Disturbance(step_amplitude=-0.4, step_time=2.5, sin_amplitudes=[0.2, 0.1],
                     sin_frequencies=[1.0, 30.0], sin_phases=[0.0, 1.0]))


def _fixed():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        return FixedTimeNTSMC()


def _mismatched_scipy(ctrl, model, plant, dist, t_eval, x0):
    """Independent reference: the mismatched loop written from the public pieces (plant
    dynamics of eq. 2 with the TRUE parameters, Controller.evaluate with the MODEL) and
    integrated by scipy's DOP853 at tight tolerance."""
    nz = ctrl.n_states

    def rhs(t, y):
        x, z = y[:4], y[4:]
        ref = REF.evaluate(np.array(t), order=2)
        out = ctrl.evaluate_state(t, x, ref, z if nz else None, model=model)
        tau = -model.J_m * float(out.u)
        return np.concatenate([dynamics(t, x, tau, plant, d=float(dist(t))), out.z_dot])

    y0 = np.concatenate([x0, np.zeros(nz)])
    sol = solve_ivp(rhs, (t_eval[0], t_eval[-1]), y0, method="DOP853", t_eval=t_eval,
                    rtol=1e-11, atol=1e-12)
    assert sol.success
    return sol.y.T


@pytest.mark.parametrize("method", ["rk4", "rk4-compiled"])
@pytest.mark.parametrize("make_ctrl", [_fixed, FiniteTimeNTSMC])
def test_mismatched_batch_equals_single_runs_of_the_other_backend(make_ctrl, method):
    """simulate(perturbed plants, model=nominal, per-run d) as a batch == each run alone on
    the other RK4 implementation (numpy <-> compiled: an independent packing) to <= 1e-10."""
    ctrl = make_ctrl()
    r = simulate(PLANTS, ctrl, REF, model=P, disturbance=DISTS, t_span=(0.0, 3.5), dt=1e-3,
                 solver=method)
    other = "rk4-compiled" if method == "rk4" else "rk4"
    assert r.x.shape == (r.t.size, 3, 4)
    for i in range(3):
        b = simulate(PLANTS[i], ctrl, REF, model=P, disturbance=DISTS[i], t_span=(0.0, 3.5),
                     dt=1e-3, solver=other)
        np.testing.assert_allclose(r.x[:, i], b.x, rtol=0, atol=1e-10)
        np.testing.assert_allclose(r.tau[:, i], b.tau, rtol=0, atol=1e-8)   # |τ| ~ 1e2 N·m
        np.testing.assert_allclose(r.e1[:, i], b.e1, rtol=0, atol=1e-10)
    md = r.metadata
    assert md["integrator"] == method
    assert md["method_requested"] == method
    assert md["params"] == P.to_dict() and md["plant_is_model"] is False
    assert md["plant"] == [q.to_dict() for q in PLANTS]
    assert md["disturbance"] == [d.to_dict() for d in DISTS]
    np.testing.assert_array_equal(r.disturbance, np.stack([d(r.t) for d in DISTS], axis=-1))
    one = r[1]
    assert one.metadata["plant"] == PLANTS[1].to_dict()
    np.testing.assert_array_equal(one.disturbance, DISTS[1](r.t))


@pytest.mark.slow
def test_mismatched_loop_matches_independent_scipy_solution():
    """Fixed-time NTSMC: RK4 at dt = 1e-3 against DOP853 rtol 1e-11 on the independently
    written mismatched loop. Measured: |Δη| 8e-8 rad, |Δη̇| 3e-7, |Δϑ| 1.5e-7 rad, |Δϑ̇| 8e-6
    rad/s, halving with dt (first order: the law is not smooth at s = 0), so the tolerances
    are 2e-7 rad / 2e-5 rad/s and halving dt must shrink the error."""
    ctrl = _fixed()
    t_eval = np.linspace(0.0, 3.5, 3501)
    r = simulate(PLANTS, ctrl, REF, model=P, disturbance=DISTS, t_span=(0.0, 3.5), dt=1e-3,
                 solver="rk4-compiled")
    fine = simulate(PLANTS[0], ctrl, REF, model=P, disturbance=DISTS[0], t_span=(0.0, 3.5),
                    dt=5e-4, save_every=2, solver="rk4-compiled")
    for i in (0, 2):
        ref_y = _mismatched_scipy(ctrl, P, PLANTS[i], DISTS[i], t_eval, np.zeros(4))
        err = np.abs(r.x[:, i] - ref_y[:, :4]).max(axis=0)
        assert np.all(err <= [2e-7, 2e-6, 2e-7, 2e-5]), err
        if i == 0:
            err_fine = np.abs(fine.x - ref_y[:, :4]).max(axis=0)
            assert np.all(err_fine < 0.7 * err), (err_fine, err)
    # the mismatch matters: the nominal-plant run is far from the perturbed one
    nominal = simulate(P, ctrl, REF, disturbance=DISTS[0], t_span=(0.0, 3.5), dt=1e-3,
                       solver="rk4-compiled")
    assert np.max(np.abs(nominal.E - r.E[:, 0])) > 1e-3


@pytest.mark.parametrize("method", ["rk4", "rk4-zoh", "auto"])
def test_per_run_disturbance_batch_equals_single_runs(method):
    # "rk4-zoh": the controller sampled every dt (1 ms)
    ctrl = FiniteTimeNTSMC(sample_time=1e-3 if method == "rk4-zoh" else 0.0)
    r = simulate(PLANTS, ctrl, REF, model=P, disturbance=DISTS, t_span=(0.0, 1.0), dt=1e-3,
                 solver=method, initial_condition="on_reference")
    for i in range(3):
        s = simulate(PLANTS[i], ctrl, REF, model=P, disturbance=DISTS[i], t_span=(0.0, 1.0),
                     dt=1e-3, solver=method, initial_condition="on_reference")
        np.testing.assert_allclose(r.x[:, i], s.x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(r.u[:, i], s.u, rtol=0, atol=1e-10)
        # on_reference: link at rest at the TRUE plant's static equilibrium
        K, Mgl = PLANTS[i].K, PLANTS[i].Mgl
        eta0, th0 = s.x[0, 0], s.x[0, 2]
        assert K * (th0 - eta0) == pytest.approx(Mgl * math.sin(eta0), abs=1e-12)


def test_plant_defaults_to_params():
    ctrl = _fixed()
    a = simulate(P, ctrl, REF, t_span=(0.0, 0.5), dt=1e-3, solver="rk4")
    b = simulate(P, ctrl, REF, t_span=(0.0, 0.5), dt=1e-3, solver="rk4", model=P)
    np.testing.assert_array_equal(a.x, b.x)
    assert a.metadata["plant_is_model"] is True and a.metadata["plant"] == P.to_dict()


def test_measured_eq18_command_realises_eq17_and_is_numpy_only():
    """feedforward="measured" (eq. 18 with the measured η) tracks
    ϑ̃ + (Mgl/K) sin η: e1 is measured against that command; the compiled backends reject
    it and "auto" falls back to the numpy RK4."""
    ctrl = _fixed()
    tr = FlatnessTrajectory(3.0, 10 * D2R, 45 * D2R, params=P).compensated
    r = simulate(P, ctrl, tr, t_span=(0.0, 3.5), dt=1e-3, initial_condition="on_reference",
                 feedforward="measured")
    assert r.metadata["integrator"] == "rk4" and r.metadata["feedforward"] == "measured"
    g = P.Mgl / P.K
    plan = tr.evaluate(r.t, order=0)[0]
    np.testing.assert_allclose(r.reference[0], plan + g * np.sin(r.x[:, 0]), rtol=0, atol=1e-15)
    np.testing.assert_allclose(r.e1, r.reference[0] - r.x[:, 2], rtol=0, atol=0)
    assert np.max(np.abs(r.e1)) < 1e-6           # tracks the state-dependent command
    with pytest.raises(InvalidParameterError, match="measured"):
        simulate(P, ctrl, REF, t_span=(0.0, 0.1), dt=1e-3, feedforward="measured",
                 solver="rk4-compiled")
    with pytest.raises(InvalidParameterError, match="feedforward"):
        simulate(P, ctrl, REF, t_span=(0.0, 0.1), dt=1e-3, feedforward="link")


@pytest.mark.parametrize("method", ["rk4", "rk4-compiled"])
def test_flagged_failure_keeps_the_other_runs(method):
    """A run that diverges is flagged (NaN from the failure on); the others are unchanged."""
    ctrl = _fixed()
    plants = (P, P.replace(J_m=0.05 * P.J_m, K=1.6 * P.K), P.replace(K=0.9 * P.K))
    r = simulate(plants, ctrl, REF, model=P, t_span=(0.0, 1.0), dt=1e-2, solver=method,
                 on_failure="flag")
    assert r.failed.tolist() == [False, True, False] and r.metadata["failed"][1] is True
    assert np.isnan(r.x[-1, 1]).all() and np.isfinite(r.x[0, 1]).all()
    for i in (0, 2):
        s = simulate(plants[i], ctrl, REF, model=P, t_span=(0.0, 1.0), dt=1e-2, solver=method)
        np.testing.assert_allclose(r.x[:, i], s.x, rtol=0, atol=1e-12)
        assert not s.failed
    with pytest.raises(Exception, match="diverged|failed"):
        simulate(plants, ctrl, REF, model=P, t_span=(0.0, 1.0), dt=1e-2, solver=method)
    with pytest.raises(InvalidParameterError, match="fixed-step"):
        simulate(plants, ctrl, REF, model=P, t_span=(0.0, 0.1), dt=1e-2, solver="scipy",
                 on_failure="flag")


@pytest.mark.parametrize(("kw", "match"), [
    ({"plant": "paper"}, "plant must be a JointParams"),
    ({"plant": []}, "plant must be a JointParams"),
    ({"disturbance": [Disturbance.none(), 1.0]}, "disturbance must be a Disturbance"),
    ({"plant": PLANTS[:2], "disturbance": DISTS}, "batch sizes disagree"),
    ({"on_failure": "ignore"}, "on_failure"),
])
def test_bad_plant_and_disturbance_arguments(kw, match):
    kw = dict(kw)
    plant = kw.pop("plant", P)
    with pytest.raises(InvalidParameterError, match=match):
        simulate(plant, _fixed(), REF, t_span=(0.0, 0.1), dt=1e-3, model=P, **kw)


@pytest.mark.parametrize(("make_ctrl", "expected"), [(_fixed, "dop853-compiled"),
                                                     (FiniteTimeNTSMC, "rk4-compiled")])
def test_auto_picks_adaptive_for_fixed_time_and_fixed_step_for_finite_time(make_ctrl,
                                                                           expected):
    r = simulate(P, make_ctrl(), REF, t_span=(0.0, 0.5))
    assert r.metadata["integrator"] == expected and r.metadata["method_requested"] == "auto"
    if expected == "dop853-compiled":       # the adaptive defaults: 1 ms grid, rtol 5e-8, rms5
        assert r.metadata["dt_s"] == 1e-3 and r.metadata["rtol"] == 5e-8
        assert r.metadata["error_norm"] == "rms5"
        assert r.metadata["solver_options"]["error_norm"] == "rms5"
    else:
        assert r.metadata["dt_s"] == 1e-4


def test_the_removed_plant_keyword_is_an_unknown_keyword_naming_model():
    with pytest.raises(UnknownKeywordError, match="plant"):
        simulate(P, _fixed(), REF, plant=PLANTS[1], t_span=(0.0, 0.3), dt=1e-3)


def test_auto_falls_back_to_numpy_for_unsupported_references():
    tr = FlatnessTrajectory(3.0, 10 * D2R, 45 * D2R, params=P)
    r = simulate(P, _fixed(), tr, t_span=(0.0, 0.2), dt=1e-3)
    assert r.metadata["integrator"] == "rk4" and r.metadata["method_requested"] == "auto"


def test_adaptive_compiled_backend_passes_plant_and_disturbances_through():
    """solver="dopri-compiled": the batch == each run alone with its plant and disturbance."""
    ctrl = _fixed()
    kw = dict(model=P, t_span=(0.0, 3.5), dt=1e-2, solver="dopri-compiled", rtol=1e-9,
              atol=1e-11)
    r = simulate(PLANTS, ctrl, REF, disturbance=DISTS, **kw)
    for i in range(3):
        b = simulate(PLANTS[i], ctrl, REF, disturbance=DISTS[i], **kw)
        np.testing.assert_allclose(r.x[:, i], b.x, rtol=0, atol=1e-12)
    # and it is the mismatched loop: close to the fixed-step run of the same problem
    f = simulate(PLANTS, ctrl, REF, model=P, disturbance=DISTS, t_span=(0.0, 3.5), dt=1e-3,
                 save_every=10)
    np.testing.assert_allclose(r.x[..., [0, 2]], f.x[..., [0, 2]], rtol=0, atol=1e-6)
