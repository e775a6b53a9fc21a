"""The simulation driver: accuracy against scipy, RK4 order, batching, errors, I/O."""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flexjoint import (
    HOTP,
    Disturbance,
    DoubtfulSettingWarning,
    FixedTimeNTSMC,
    InvalidParameterError,
    JointParams,
    SimulationDivergedError,
    SimulationResult,
    UnknownKeywordError,
    UnknownOptionError,
    simulate,
)
from flexjoint import FiniteTimeNTSMC as _FiniteTimeNTSMC
from flexjoint.control import Controller
from flexjoint.simulation import available_backends, register_backend

P = JointParams.paper()
D2R = math.pi / 180


def _ref(eta0_deg=15.0):
    return HOTP(4.2146e-3, 2.928, eta0_deg * D2R, 45 * D2R)


# These tests check the continuous-time loop (integrators against each other, the order of
# RK4, theory): their controllers are the continuous idealisation (sample_time=0). The
# sampled default is tested in tests/test_simulate_sampling.py.
def FiniteTimeNTSMC(**kw):  # noqa: N802 - the continuous law under its usual name
    return _FiniteTimeNTSMC(**{"sample_time": 0.0, **kw})


def _fixed(**kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        return FixedTimeNTSMC(**{"sample_time": 0.0, **kw})


@dataclass(frozen=True)
class _PD(Controller):
    """Smooth test controller (feedback linearising PD): u = -φ - kp e1 - kd e2."""

    kp: float = 25.0
    kd: float = 10.0
    sample_time: float = 0.0
    name: ClassVar[str] = "pd-test"

    def _law(self, t, e1, e2, phi, z):
        return (-phi - self.kp * e1 - self.kd * e2, np.zeros((*np.shape(e1), 0)),
                {"s": e2 + e1})


def _independent_reference_solution(ctrl, ref, t_eval, x0):
    """Plant eq. 2 + controller integrated by solve_ivp with its own right-hand side."""
    K, Jm, Jl, Mgl = P.K, P.J_m, P.J_l, P.Mgl

    def rhs(t, y):
        x = y[:4]
        r = ref.evaluate(np.array(t), order=2)
        out = ctrl.evaluate_state(t, x, r, y[4:], model=P)
        tau = -Jm * float(out.u)
        return [x[1], (K * (x[2] - x[0]) - Mgl * math.sin(x[0])) / Jl, x[3],
                (tau - K * (x[2] - x[0])) / Jm, *np.atleast_1d(out.z_dot)]

    y0 = np.concatenate([x0, np.zeros(ctrl.n_states)])
    sol = solve_ivp(rhs, (t_eval[0], t_eval[-1]), y0, t_eval=t_eval, method="DOP853",
                    rtol=1e-12, atol=1e-13)
    assert sol.success
    return sol.y


@pytest.mark.slow
def test_rk4_matches_scipy_on_fixed_time_loop():
    """RK4 (dt = 1e-4) vs DOP853 (rtol 1e-10): e1(t) agrees to 1e-9 rad over 0-1.5 s."""
    c = _fixed(T_s=1.0)
    a = simulate(P, c, _ref(), t_span=(0.0, 1.5), dt=1e-4, save_every=50, solver="rk4")
    b = simulate(P, c, _ref(), t_span=(0.0, 1.5), dt=1e-4, save_every=50, solver="scipy")
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_allclose(a.e1, b.e1, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-8)
    assert b.metadata["integrator"] == "scipy" and b.metadata["scipy_method"] == "DOP853"


@pytest.mark.slow
def test_rk4_matches_independent_solver_for_both_controllers():
    t_eval = np.linspace(0.0, 1.0, 11)
    for c in (_fixed(T_s=2.0), FiniteTimeNTSMC()):
        res = simulate(P, c, _ref(5.0), t_span=(0.0, 1.0), dt=1e-4, save_every=1000)
        y = _independent_reference_solution(c, _ref(5.0), t_eval, np.zeros(4))
        np.testing.assert_allclose(res.x, y[:4].T, rtol=0, atol=1e-6)


def test_rk4_is_fourth_order_on_a_smooth_problem():
    ctrl = _PD()
    ref = _ref(15.0)
    exact = _independent_reference_solution(ctrl, ref, np.array([0.0, 1.0]), np.zeros(4))[:4, -1]
    errs = []
    for dt in (0.04, 0.02, 0.01):
        r = simulate(P, ctrl, ref, t_span=(0.0, 1.0), dt=dt)
        errs.append(np.max(np.abs(r.x[-1] - exact)))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(np.abs(orders - 4.0) < 0.3), (errs, orders)


def test_batch_equals_individual_runs():
    refs = [_ref(5.0), _ref(15.0)]
    ctrls = [_fixed(T_s=1.0), _fixed(T_s=2.0)]
    batch = simulate(P, ctrls, refs, t_span=(0.0, 0.6), dt=1e-3)
    assert batch.batch_shape == (2,)
    for i in range(2):
        one = simulate(P, ctrls[i], refs[i], t_span=(0.0, 0.6), dt=1e-3)
        np.testing.assert_allclose(batch.x[:, i], one.x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(batch.u[:, i], one.u, rtol=0, atol=1e-9)
        sub = batch[i]
        assert sub.metadata["controller"]["T_s"] == ctrls[i].T_s
        np.testing.assert_array_equal(sub.e1, batch.e1[:, i])
    x0 = np.array([[0, 0, 0, 0], [0.01, 0, 0.02, 0.0]])
    b2 = simulate(P, FiniteTimeNTSMC(), _ref(), t_span=(0.0, 0.3), dt=1e-3, x0=x0)
    one = simulate(P, FiniteTimeNTSMC(), _ref(), t_span=(0.0, 0.3), dt=1e-3, x0=x0[1])
    np.testing.assert_allclose(b2.x[:, 1], one.x, rtol=0, atol=1e-12)


def test_result_fields_and_metadata():
    r = simulate(P, FiniteTimeNTSMC(), _ref(15.0), t_span=(0.0, 0.5), dt=1e-3, save_every=7)
    n = r.t.size
    assert r.t[-1] == pytest.approx(0.5, abs=1e-12) and n == 73  # 0, 7, ..., 497, 500 steps
    assert r.x.shape == (n, 4) and r.z.shape == (n, 1) and r.reference.shape == (3, n)
    # the definitions of eqs. 3-5
    np.testing.assert_allclose(r.e1, r.reference[0] - r.x[:, 2], rtol=0, atol=0)
    np.testing.assert_allclose(r.E, r.x[:, 0] - r.x[:, 2], rtol=0, atol=0)
    np.testing.assert_allclose(r.tau, -P.J_m * r.u, rtol=0, atol=1e-12)
    assert r.e1[0] == pytest.approx(15 * D2R, abs=1e-15)   # rest at 0, reference at η0
    md = r.metadata
    assert md["initial_condition"] == "rest_at_zero" and "e1(0)" in md["initial_condition_reading"]
    # default method "auto": the compiled RK4 for this supported problem (recorded)
    assert md["integrator"] == "rk4-compiled" and md["method_requested"] == "auto"
    assert md["dt_s"] == pytest.approx(1e-3)
    assert md["controller"]["type"] == "finite-time" and md["controller"]["q1"] == 70.0
    assert md["params"] == P.to_dict() and md["feedforward"] == "none"
    json.dumps(r.to_dict(), allow_nan=False)


def test_dt_is_adjusted_to_divide_the_span():
    r = simulate(P, FiniteTimeNTSMC(), _ref(), t_span=(0.0, 0.1), dt=0.003)
    assert r.metadata["n_steps"] == 34
    assert r.metadata["dt_s"] == pytest.approx(0.1 / 34, abs=1e-15)
    assert r.t[-1] == pytest.approx(0.1, abs=1e-15)


def test_on_reference_initial_condition():
    r = simulate(P, _fixed(), _ref(15.0), t_span=(0.0, 0.01), dt=1e-3,
                 initial_condition="on_reference")
    assert r.e1[0] == 0.0
    eta, th = r.x[0, 0], r.x[0, 2]
    assert P.K * (th - eta) == pytest.approx(P.Mgl * math.sin(eta), abs=1e-12)


def test_gravity_compensated_reference():
    ref = _ref(15.0)
    r = simulate(P, _fixed(), ref, t_span=(0.0, 3.0), dt=1e-3, feedforward="static",
                 save_every=10)
    base = ref.evaluate(r.t, order=0)[0]
    g = P.Mgl / P.K
    np.testing.assert_allclose(r.reference[0], base + g * np.sin(base), rtol=0, atol=1e-14)
    # derivative rows are the time derivatives of row 0 (central differences)
    h = r.t[1] - r.t[0]
    fd = np.gradient(r.reference[0], h, edge_order=2)
    np.testing.assert_allclose(r.reference[1], fd, rtol=0, atol=1e-4)
    fd2 = np.gradient(r.reference[1], h, edge_order=2)
    away = np.abs(r.t - ref.t_f) > 3 * h        # the jerk of the HOTP jumps at t_f
    np.testing.assert_allclose(r.reference[2][away], fd2[away], rtol=0, atol=1e-3)
    assert "eq. 18" in r.metadata["tracked_reference"]
    # starting on the reference, the link ends oscillating about 45° (not 45° - (Mgl/K)sin 45°)
    r2 = simulate(P, _fixed(), ref, t_span=(0.0, 5.0), dt=1e-3, feedforward="static",
                  initial_condition="on_reference", save_every=10)
    tail = r2.t > 3.0
    assert np.mean(r2.x[tail, 0]) == pytest.approx(45 * D2R, abs=5e-3)


@pytest.mark.slow
@pytest.mark.parametrize(("step", "atol"), [(0.0, 1e-8), (5.0, 2e-5)])
def test_disturbance_enters_the_motor_equation(step, atol):
    """Against scipy: smooth d to 1e-8 rad; a step makes fixed-step RK4 first order in the one
    step that straddles the jump (measured 5.3e-6 rad at dt = 1e-4), hence the looser atol."""
    d = Disturbance(step_amplitude=step, step_time=0.2, sin_amplitudes=[2.0],
                    sin_frequencies=[7.0], sin_phases=[0.3])
    c = _fixed(T_s=1.0)
    a = simulate(P, c, _ref(), t_span=(0.0, 0.6), dt=1e-4, save_every=100, disturbance=d,
                 solver="rk4")
    b = simulate(P, c, _ref(), t_span=(0.0, 0.6), dt=1e-4, save_every=100, disturbance=d,
                 solver="scipy", rtol=1e-11, atol=1e-12)
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=atol)
    clean = simulate(P, c, _ref(), t_span=(0.0, 0.6), dt=1e-4, save_every=100)
    assert np.max(np.abs(a.e1 - clean.e1)) > 1e-4
    np.testing.assert_allclose(a.disturbance, d(a.t), rtol=0, atol=0)
    assert a.metadata["disturbance"]["step_amplitude_Nm"] == step


@pytest.mark.slow
def test_band_limited_disturbance_rms_and_seed():
    d1 = Disturbance.band_limited(0.5, 1.0, 5.0, 40, rng=123)
    d2 = Disturbance.band_limited(0.5, 1.0, 5.0, 40, rng=123)
    assert d1 == d2 and d1.seed == 123
    t = np.linspace(0, 200, 400_001)
    assert np.sqrt(np.mean(d1(t) ** 2)) == pytest.approx(0.5, abs=0.02)
    assert Disturbance.from_dict(d1.to_dict()) == d1
    d3 = Disturbance.band_limited(0.5, 1.0, 5.0, 40, rng=np.random.default_rng(5))
    assert d3 != d1
    with pytest.raises(InvalidParameterError, match="equal lengths"):
        Disturbance(sin_amplitudes=[1, 2], sin_frequencies=[1])
    with pytest.raises(InvalidParameterError, match="f_hi must be >= f_lo"):
        Disturbance.band_limited(1.0, 5.0, 1.0)
    assert Disturbance.none().is_zero and float(Disturbance.none()(3.0)) == 0.0


def test_divergence_is_reported_with_time_and_fix():
    c = FiniteTimeNTSMC(kappa2=1e5)
    with pytest.raises(SimulationDivergedError, match=r"diverged at t=.* s: .*reduce dt") as ei:
        simulate(P, c, _ref(), t_span=(0.0, 1.0), dt=1e-2, solver="rk4")
    assert ei.value.time is not None and 0 < ei.value.time <= 1.0
    with pytest.raises(SimulationDivergedError, match="max_abs_state"):
        simulate(P, _fixed(), _ref(), t_span=(0.0, 0.1), dt=1e-3, max_abs_state=0.1,
                 solver="rk4")
    # the default ("auto" -> compiled RK4) reports the same failure time and a fix
    with pytest.raises(SimulationDivergedError, match=r"failed at t=.* s: .*reduce dt") as e2:
        simulate(P, c, _ref(), t_span=(0.0, 1.0), dt=1e-2)
    assert e2.value.time == pytest.approx(ei.value.time, abs=1e-12)


@pytest.mark.parametrize(("kw", "exc", "match"), [
    ({"foo": 1}, UnknownOptionError, "unknown key 'foo'"),
    ({"dtt": 1e-3}, UnknownOptionError, "did you mean 'dt'"),
    ({"dt": 0.0}, InvalidParameterError, "dt must be > 0"),
    ({"dt": 10.0}, InvalidParameterError, "dt must be <= the span"),
    ({"t_span": (1.0, 0.0)}, InvalidParameterError, "LO < HI"),
    ({"solver": "euler"}, InvalidParameterError, "solver must be one of"),
    ({"method": "rk4"}, UnknownKeywordError, "did you mean .solver."),
    ({"x0": np.zeros(3)}, InvalidParameterError, "trailing axis of length 4"),
    ({"x0": "somewhere"}, InvalidParameterError, "x0 must be"),
    ({"save_every": 0}, InvalidParameterError, "save_every must be an integer >= 1"),
    ({"disturbance": 3.0}, InvalidParameterError, "disturbance must be a Disturbance"),
    ({"feedforward": "yes"}, InvalidParameterError, "feedforward"),
])
def test_invalid_options_are_rejected_by_name(kw, exc, match):
    kw = {"t_span": (0.0, 0.01), "dt": 1e-3, **kw}
    with pytest.raises(exc, match=match):
        simulate(P, FiniteTimeNTSMC(), _ref(), **kw)


def test_invalid_models_are_rejected():
    with pytest.raises(InvalidParameterError, match="controller must be a Controller"):
        simulate(P, "fixed", _ref(), t_span=(0, 0.01), dt=1e-3)
    with pytest.raises(InvalidParameterError, match="reference must be a Trajectory"):
        simulate(P, FiniteTimeNTSMC(), lambda t: t, t_span=(0, 0.01), dt=1e-3)
    with pytest.raises(InvalidParameterError, match="one controller type"):
        simulate(P, [FiniteTimeNTSMC(), _fixed()], _ref(), t_span=(0, 0.01), dt=1e-3)
    with pytest.raises(InvalidParameterError, match="batch sizes disagree"):
        simulate(P, [_fixed(), _fixed()], [_ref(), _ref(), _ref()], t_span=(0, 0.01), dt=1e-3)
    with pytest.raises(InvalidParameterError, match="plant must be a JointParams"):
        simulate({"K": 1}, FiniteTimeNTSMC(), _ref(), t_span=(0, 0.01), dt=1e-3)


def test_backend_registry_hook():
    from flexjoint.simulation import get_backend, unregister_backend

    calls = []

    def wrapped(problem):
        calls.append(problem.n_steps)
        return get_backend("rk4")(problem)

    register_backend("test-wrapped", wrapped, overwrite=True)
    try:
        assert "test-wrapped" in available_backends()
        a = simulate(P, _fixed(), _ref(), t_span=(0.0, 0.05), dt=1e-3, solver="test-wrapped")
        b = simulate(P, _fixed(), _ref(), t_span=(0.0, 0.05), dt=1e-3, solver="rk4")
        np.testing.assert_array_equal(a.x, b.x)
        assert calls == [50]
        with pytest.raises(InvalidParameterError, match="already registered"):
            register_backend("test-wrapped", wrapped)
    finally:
        unregister_backend("test-wrapped")


def test_save_and_load_roundtrip(tmp_path):
    r = simulate(P, FiniteTimeNTSMC(), _ref(), t_span=(0.0, 0.05), dt=1e-3)
    p = r.save(tmp_path / "run.npz")
    back = SimulationResult.load(p)
    np.testing.assert_array_equal(back.x, r.x)
    np.testing.assert_array_equal(back.reference, r.reference)
    assert back.metadata["controller"] == r.metadata["controller"]
    pj = r.save(tmp_path / "run.json")
    data = json.loads(pj.read_text())
    assert data["metadata"]["integrator"] == r.metadata["integrator"]
    assert len(data["t_s"]) == r.t.size
    with pytest.raises(InvalidParameterError, match=r"\.npz or \.json"):
        r.save(tmp_path / "run.txt")


def test_band_limited_rejects_negative_seed():
    with pytest.raises(InvalidParameterError, match="rng seed must be >= 0, got -1"):
        Disturbance.band_limited(1.0, 1.0, 2.0, rng=-1)


def test_time_span_beyond_float_resolution_is_refused():
    """t_span far from 0 with a step below ~1000 ulp of t: refused, naming the fix."""
    with pytest.raises(InvalidParameterError, match="shift the span"):
        simulate(P, FiniteTimeNTSMC(), _ref(), t_span=(1e17, 1e17 + 100.0))
    # the same span near 0 runs
    r = simulate(P, FiniteTimeNTSMC(), _ref(), t_span=(0.0, 0.01), dt=1e-3)
    assert r.success


def test_tiny_xi_is_refused_with_the_reason():
    with pytest.raises(InvalidParameterError, match="xi=5e-324 rad is too small"):
        _fixed(xi=5e-324)


def test_scipy_method_names_are_scipys():
    """The option check's constant list is exactly solve_ivp's methods (no scipy import at
    validation time, but the same names)."""
    from scipy.integrate._ivp.ivp import METHODS

    from flexjoint.simulation.problem import SCIPY_METHODS

    assert set(SCIPY_METHODS) == set(METHODS)
