"""One controller model: the sample time is a property of the controller (issue 22).

``sample_time`` [s] on every controller, default 5e-4 s (2 kHz), 0 = the continuous
idealisation. Sampled: the law at t_k = t0 + k·T_s from the state at t_k, the torque held
(zero-order hold), the plant integrated between samples by RK4 with m substeps
(``m = max(1, ⌈ω_max·T_s/0.1⌉, ⌈T_s/dt⌉)``). The independent reference is scipy's
solve_ivp integrating the plant piecewise between the sample instants.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from flexjoint import (
    HOTP,
    DoubtfulSettingWarning,
    FiniteTimeNTSMC,
    FixedTimeNTSMC,
    InvalidParameterError,
    JointParams,
    simulate,
)
from flexjoint.control.base import DEFAULT_SAMPLE_TIME
from flexjoint.control.pd_feedforward import MotorPDFeedforward
from flexjoint.control.pd_gravity import PDGravity
from flexjoint.simulation.problem import fastest_mode, substeps_for

P = JointParams.paper()
D2R = math.pi / 180
REF = HOTP(4.2146e-3, 2.928, 15 * D2R, 45 * D2R)


def _fixed(**kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        return FixedTimeNTSMC(**kw)


@pytest.mark.parametrize("cls", [FixedTimeNTSMC, FiniteTimeNTSMC, PDGravity,
                                 MotorPDFeedforward])
def test_every_controller_has_the_sample_time(cls):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        c = cls()
        assert c.sample_time == DEFAULT_SAMPLE_TIME == 5e-4 and c.sampled
        assert c.to_dict()["sample_time"] == 5e-4
        zero = c.with_sample_time(0)
    assert zero.sample_time == 0.0 and not zero.sampled
    for bad in (-1e-4, float("nan"), float("inf"), "fast", True):
        with pytest.raises(InvalidParameterError, match="sample_time") as ei:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", DoubtfulSettingWarning)
                cls(sample_time=bad)
        assert "\n" not in str(ei.value)


def test_default_is_the_sampled_loop_equal_to_scipy_between_samples():
    c = _fixed()
    res = simulate(P, c, REF, (0.0, 0.5))
    md = res.metadata
    assert md["integrator"] == "rk4-zoh-compiled" and md["method_requested"] == "auto"
    assert md["sample_time_s"] == pytest.approx(5e-4, rel=1e-12) and md["substeps"] == 1
    assert md["controller"]["sample_time"] == 5e-4
    assert np.allclose(np.diff(res.t), 5e-4, rtol=1e-9, atol=0)
    ref = simulate(P, c, REF, (0.0, 0.5), solver="scipy", rtol=1e-11, atol=1e-13)
    assert ref.metadata["sample_time_s"] == md["sample_time_s"]
    # RK4 at dt = T_s on a plant whose mode is 5.2 rad/s: ~1e-13 (measured 5e-13)
    np.testing.assert_allclose(res.x, ref.x, rtol=0, atol=1e-10)
    # and it is the sampled loop, not the continuous one (which differs by ~1e-4 rad here)
    cont = simulate(P, c.with_sample_time(0), REF, (0.0, 0.5), solver="scipy", rtol=1e-11,
                    atol=1e-13, dt=5e-4)
    assert np.abs(cont.x - ref.x).max() > 1e-6


def test_substeps_between_samples_converge_to_the_scipy_reference():
    c = _fixed(sample_time=2e-3)
    ref = simulate(P, c, REF, (0.0, 0.4), solver="scipy", rtol=1e-11, atol=1e-13)
    errs = []
    for dt in (2e-3, 1e-3, 5e-4):
        r = simulate(P, c, REF, (0.0, 0.4), dt=dt)
        assert r.metadata["substeps"] == round(2e-3 / dt)
        np.testing.assert_allclose(r.t, ref.t, rtol=0, atol=1e-12)   # saved at the samples
        errs.append(float(np.abs(r.x - ref.x).max()))
    assert errs[-1] < 1e-11
    assert errs[0] >= errs[1] >= errs[2]


def test_sample_time_to_zero_converges_to_the_continuous_loop():
    c = _fixed()
    cont = simulate(P, c.with_sample_time(0), REF, (0.0, 1.0), solver="scipy", rtol=1e-11,
                    atol=1e-13, dt=4e-3)
    errs = []
    for ts in (4e-3, 2e-3, 1e-3):
        r = simulate(P, c.with_sample_time(ts), REF, (0.0, 1.0), dt=ts / 4)
        r4 = r.x[:: round(4e-3 / ts)]                    # on the 4 ms grid
        errs.append(float(np.abs(r4[:, 2] - cont.x[:, 2]).max()))
    # the zero-order hold is a first-order approximation: halving T_s halves the error
    assert errs[0] > errs[1] > errs[2] > 0
    for a, b in zip(errs, errs[1:], strict=False):
        assert 1.5 < a / b < 2.7


def test_bad_sample_time_for_the_run_and_backends_that_cannot_sample():
    with pytest.raises(InvalidParameterError, match=r"sample_time 0.5 s is larger than the "
                       r"run's span 0.1 s") as ei:
        simulate(P, _fixed(sample_time=0.5), REF, (0.0, 0.1))
    assert "\n" not in str(ei.value)
    for name in ("dop853-compiled", "rk4-compiled", "rk4", "dopri-compiled"):
        with pytest.raises(InvalidParameterError, match=rf"{name} integrates the continuous "
                           r"loop .* pass sample_time=0 to the controller or solver='auto'"):
            simulate(P, _fixed(), REF, (0.0, 0.1), solver=name)
    with pytest.raises(InvalidParameterError, match="samples the controller, whose "
                       "sample_time is 0"):
        simulate(P, _fixed(sample_time=0), REF, (0.0, 0.1), solver="rk4-zoh-compiled")
    with pytest.raises(InvalidParameterError, match="must share sample_time"):
        simulate(P, [_fixed(), _fixed(sample_time=1e-3)], [REF, REF], (0.0, 0.1))


def test_numpy_and_compiled_sampled_paths_agree_with_substeps():
    c = FiniteTimeNTSMC(sample_time=1e-3)
    a = simulate(P, c, REF, (0.0, 0.3), dt=2.5e-4)
    b = simulate(P, c, REF, (0.0, 0.3), dt=2.5e-4, solver="rk4-zoh")
    assert a.metadata["substeps"] == b.metadata["substeps"] == 4
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-11)
    np.testing.assert_allclose(a.z, b.z, rtol=0, atol=1e-11)


def test_substep_rule():
    w = fastest_mode(P)
    assert w == pytest.approx(math.sqrt(P.K * (1 / P.J_l + 1 / P.J_m)), rel=1e-12)
    assert substeps_for(5e-4, w) == 1
    assert substeps_for(5e-4, 5466.0) == 28              # 870 Hz at 2 kHz: ω·dt <= 0.1
    assert substeps_for(5e-4, 1.0, dt_max=1e-4) == 5


@pytest.mark.slow
def test_arm_sampled_compiled_equals_scipy_between_samples():
    from flexjoint.models.arm import ElasticJointArm
    from flexjoint.trajectories.arm_feedforward import ArmMotorReference
    from flexjoint.trajectories.joint_space import joint_plan

    arm = ElasticJointArm.from_robot("planar2")
    plan = joint_plan("flat9", np.zeros(2), np.radians([60.0, -30.0]), 1.5)
    ref = ArmMotorReference(arm, plan, "exact")
    c = _fixed(xi=0.35)
    r = simulate(arm, c, ref, (0.0, 0.3), initial_condition="on_reference")
    assert r.metadata["integrator"] == "arm-compiled-rk4" and r.metadata["substeps"] == 1
    s = simulate(arm, c, ref, (0.0, 0.3), initial_condition="on_reference", solver="scipy",
                 rtol=1e-11, atol=1e-12)
    # RK4 at 0.5 ms on planar2's modes (~100 rad/s): measured 7e-10 rad over 0.6 s
    np.testing.assert_allclose(r.x, s.x, rtol=0, atol=5e-9)
    r5 = simulate(arm, c, ref, (0.0, 0.3), initial_condition="on_reference", dt=1e-4)
    assert r5.metadata["substeps"] == 5
    assert np.abs(r5.x - s.x).max() < 0.05 * np.abs(r.x - s.x).max()


def test_nyquist_note_names_the_mode_and_the_rate():
    from flexjoint.models.arm import ElasticJointArm
    from flexjoint.simulation.problem import nyquist_note

    ur5 = ElasticJointArm.from_robot("ur5")
    note = nyquist_note(ur5, 5e-4)
    # the wrist's two-mass mode, √(K/B + λ_max(M⁻¹K)) / 2π, against the 1 kHz Nyquist rate
    f = fastest_mode(ur5) / (2 * math.pi)
    assert 800 < f < 1000
    assert note is not None and f"{f:.4g} Hz" in note and "1000 Hz" in note
    assert "2000 Hz controller" in note and "\n" not in note
    assert nyquist_note(ur5, 1e-4) is None                 # 10 kHz: Nyquist 5 kHz
    assert nyquist_note(ur5, 0.0) is None                  # continuous
    assert nyquist_note(ElasticJointArm.from_robot("planar2"), 5e-4) is None
    assert nyquist_note(P, 5e-4) is None


class _Torque:
    """A one-joint feed-forward torque τ_ff(t) [N·m] (the ArmMotorReference interface)."""

    def torque(self, t):
        t = np.asarray(t, dtype=float)
        return (5.0 + 2.0 * np.sin(3.0 * t))[..., None]


@pytest.mark.parametrize("model", ["joint", "arm"])
def test_pd_feedforward_one_joint_on_rk4_zoh(model):
    """pd-feedforward (per-joint gain arrays of shape (1,)) on a one-joint model, numpy
    rk4-zoh: one run has no extra axis (its law from scalar errors is (1,)), the feed-forward
    of the post-run evaluation broadcasts over time only (not against the batch axis), and
    the run equals scipy's piecewise integration of the same sampled loop (rtol 1e-11) and a
    batch of one / of two identical runs."""
    from flexjoint.models.arm import ElasticJointArm

    plant = P if model == "joint" else ElasticJointArm.single_joint(P)
    c = MotorPDFeedforward(kp=[1200.0], kd=[300.0], motor_inertia=[P.J_m], reference=_Torque(),
                           sample_time=5e-4)
    kw = dict(t_span=(0.0, 1.0), dt=5e-4, save_every=1)
    r = simulate(plant, c, REF, solver="rk4-zoh", **kw)
    assert r.tau.shape == r.e1.shape == r.t.shape
    ref = simulate(plant, c, REF, solver="scipy", rtol=1e-12, atol=1e-14, **kw)
    np.testing.assert_allclose(r.tau, ref.tau, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(r.e1, ref.e1, rtol=0, atol=1e-11)
    # the law at the end of the run, by hand: τ = k_p e1 + k_d e2 + τ_ff(t)
    want = 1200.0 * r.e1 + 300.0 * r.e2 + 5.0 + 2.0 * np.sin(3.0 * r.t)
    np.testing.assert_allclose(r.tau, want, rtol=1e-12, atol=1e-9)
    for B in (1, 2):
        rb = simulate(plant, c, REF, solver="rk4-zoh", x0=np.zeros((B, 4)), **kw)
        assert rb.tau.shape == (r.t.size, B)
        for b in range(B):
            np.testing.assert_array_equal(rb.tau[:, b], r.tau)
