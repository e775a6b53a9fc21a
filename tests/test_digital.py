"""The digital controller's measurement/actuation chain, observers and friction (issue 27)."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from flexjoint import simulate
from flexjoint.control.interface import DigitalInterface, InterfaceError
from flexjoint.control.observer import LuenbergerObserver, NonlinearObserver, ObserverPoleError
from flexjoint.errors import InvalidParameterError
from flexjoint.experiments.section42 import paper_fixed_time, paper_reference
from flexjoint.models.friction import FrictionError, JointFriction, with_friction
from flexjoint.models.params import JointParams

P = JointParams.paper()
REF = paper_reference(5.0)
LAW = paper_fixed_time(1.0)
FRICTION = JointFriction(viscous=0.5, coulomb=2.0, static=3.0)


def _run(iface=None, plant=P, *, law=LAW, span=(0.0, 3.0), T=5e-4, **kw):
    c = law.with_sample_time(T)
    if iface is not None:
        c = c.with_interface(iface)
    return simulate(plant, c, REF, span, model=P, **kw)


# ------------------------------------------------------------------ ideal chain = rk4-zoh
@pytest.mark.parametrize("law", ["fixed", "finite"])
def test_ideal_interface_equals_rk4_zoh_compiled(law):
    from flexjoint.control import FiniteTimeNTSMC

    ctrl = LAW if law == "fixed" else FiniteTimeNTSMC()
    a = _run(law=ctrl, solver="rk4-zoh-compiled")
    b = _run(DigitalInterface.ideal(), law=ctrl, solver="digital")
    assert b.metadata["integrator"] == "digital"
    np.testing.assert_allclose(b.x, a.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.z, a.z, rtol=0, atol=1e-12)
    scale = np.max(np.abs(a.tau))
    assert np.max(np.abs(b.tau - a.tau)) <= 1e-12 * scale


def test_auto_picks_digital_and_others_refuse():
    iface = DigitalInterface(delay_samples=1)
    assert _run(iface).metadata["integrator"] == "digital"
    assert _run(None, with_friction(P, FRICTION)).metadata["integrator"] == "digital"
    assert _run(DigitalInterface()).metadata["integrator"] == "rk4-zoh-compiled"
    for solver in ("rk4-zoh-compiled", "rk4-zoh", "scipy"):
        with pytest.raises(InvalidParameterError, match="digital"):
            _run(iface, solver=solver)
    with pytest.raises(InvalidParameterError, match="digital"):
        _run(None, with_friction(P, FRICTION), solver="rk4-zoh")


# ------------------------------------------------------------------ continuous limit
def test_continuous_limit_trend_over_three_rates():
    from flexjoint.analysis.metrics import tracking_metrics

    cont = tracking_metrics(_run(T=0.0, span=(0.0, 5.0), dt=1e-4), REF.t_f)
    gaps = []
    for T in (5e-4, 2e-4, 1e-4):               # 2, 5, 10 kHz
        m = tracking_metrics(_run(DigitalInterface(), T=T, span=(0.0, 5.0), solver="digital"),
                             REF.t_f)
        gaps.append([abs(m[k] - cont[k]) for k in
                     ("iae", "residual_vibration_amplitude_rad")])
    gaps = np.array(gaps)
    assert np.all(np.diff(gaps, axis=0) < 0), gaps       # each metric closer at each rate
    assert np.all(gaps[-1] < 1e-3 * np.array([cont["iae"], 0.0726])), gaps


# ------------------------------------------------------------------ encoders, delay, limits
def test_quantisation_error_is_at_most_half_a_count():
    iface = DigitalInterface(motor_counts=2 ** 10, link_counts=2 ** 8)
    r = _run(iface)
    for meas, true, counts in ((r.signals["theta_hat"], r.x[:, 2], 2 ** 10),
                               (r.signals["q_hat"], r.x[:, 0], 2 ** 8)):
        d = 2 * math.pi / counts
        err = np.abs(meas - true)
        assert err.max() <= 0.5 * d * (1 + 1e-12)
        assert err.max() > 0.4 * d                       # it does quantise
        np.testing.assert_allclose(meas / d, np.round(meas / d), atol=1e-9)


def test_velocity_by_difference_of_the_quantised_angle():
    T = 5e-4
    r = _run(DigitalInterface.encoders(12), T=T)
    th = r.signals["theta_hat"]
    np.testing.assert_allclose(r.signals["theta_dot_hat"][1:], np.diff(th) / T, atol=1e-9)
    assert r.signals["theta_dot_hat"][0] == 0.0


@pytest.mark.parametrize("d", [1, 2])
def test_delay_applies_the_torque_of_sample_k_minus_d(d):
    r = _run(DigitalInterface(delay_samples=d), span=(0.0, 1.0))
    assert np.all(r.tau[:d] == 0.0)
    k = np.arange(d, r.t.size, 37)
    # independent: the numpy law at the exact state of sample k - d
    out = LAW.evaluate_state(r.t[k - d], r.x[k - d], REF.evaluate(r.t[k - d], order=2),
                             model=P)
    np.testing.assert_allclose(r.tau[k], -P.J_m * out.u, rtol=1e-9, atol=1e-9)


def test_torque_saturation_and_rate_limit_hold():
    T = 5e-4
    r = _run(DigitalInterface(torque_limit=150.0, torque_rate_limit=2e4), T=T,
             on_failure="flag")
    assert np.max(np.abs(r.tau)) <= 150.0 + 1e-12
    assert np.max(np.abs(r.tau)) > 149.0                    # the limit is reached
    assert np.max(np.abs(np.diff(r.tau))) <= 2e4 * T * (1 + 1e-12)


def test_noise_is_seeded_and_recorded():
    iface = DigitalInterface(noise_std=1e-4, noise_seed=7)
    a, b = _run(iface, span=(0, 0.5)), _run(iface, span=(0, 0.5))
    c = _run(DigitalInterface(noise_std=1e-4, noise_seed=8), span=(0, 0.5))
    np.testing.assert_array_equal(a.x, b.x)
    assert np.max(np.abs(a.x - c.x)) > 0
    rec = a.metadata["integrator_stats"]["digital"]
    assert rec["noise"]["seed"] == 7 and rec["noise"]["std_rad"] == 1e-4
    assert a.metadata["controller"]["interface"]["noise_seed"] == 7


# ------------------------------------------------------------------ observers
def test_luenberger_error_decays_at_the_rate_its_poles_promise():
    """Linear plant (Mgl = 0: the linearisation is exact): the estimation error follows
    ((I − MC)Φ)^k e0 and its slowest pole's rate."""
    lin = JointParams(K=120.0, J_m=10.0, J_l=8.0, Mgl=0.0)
    poles = (-20.0, -30.0, -40.0, -50.0)
    T = 1e-3
    obs = LuenbergerObserver(poles=poles)
    c = LAW.with_sample_time(T).with_interface(sensing="motor+observer", observer=obs)
    x0 = np.array([0.05, 0.0, 0.0, 0.0])         # estimate starts at (θ, 0, θ, 0) = 0
    r = simulate(lin, c, REF, (0.0, 0.6), model=lin, x0=x0)
    est = np.stack([r.signals["q_hat"], r.signals["theta_hat"],
                    r.signals["theta_dot_hat"]], axis=-1)
    err = r.x[:, [0, 2, 3]] - est
    des = obs.design(lin, T)
    G = des.error_matrix
    e = x0 - np.zeros(4)
    pred = []
    for _ in range(r.t.size):
        pred.append(e[[0, 2, 3]])
        e = G @ e
    pred = np.array(pred)
    np.testing.assert_allclose(err, pred, atol=1e-7 * 0.05)
    w = (r.t >= 0.25) & (r.t <= 0.55)
    slope = np.polyfit(r.t[w], np.log(np.linalg.norm(err[w], axis=1)), 1)[0]
    assert abs(slope + des.decay_rate) <= 0.1 * des.decay_rate, (slope, des.decay_rate)


def test_nonlinear_observer_is_exact_on_the_nominal_plant_from_rest():
    r = _run(DigitalInterface(sensing="motor+observer", observer=NonlinearObserver()))
    np.testing.assert_allclose(r.signals["q_hat"], r.x[:, 0], atol=1e-12)
    np.testing.assert_allclose(r.signals["theta_dot_hat"], r.x[:, 3], atol=1e-10)


def test_observer_loop_approaches_full_state_as_poles_move_left():
    from flexjoint.analysis.metrics import tracking_metrics

    x0 = np.array([0.02, 0.0, 0.0, 0.0])            # a link offset the observer must find
    full = tracking_metrics(_run(DigitalInterface(), x0=x0, solver="digital", span=(0, 4)),
                            REF.t_f)
    gaps = []
    for scale in (3.0, 6.0, 12.0):
        iface = DigitalInterface(sensing="motor+observer",
                                 observer=LuenbergerObserver(scale=scale))
        m = tracking_metrics(_run(iface, x0=x0, span=(0, 4)), REF.t_f)
        gaps.append([abs(m[k] - full[k]) for k in ("iae", "residual_vibration_amplitude_rad")])
    gaps = np.array(gaps)
    assert np.all(np.diff(gaps, axis=0) < 0), gaps


# ------------------------------------------------------------------ friction
def test_friction_energy_balance():
    """E(t) − E(0) = ∫ τ θ̇ dt − ∫ τ_f(θ̇) θ̇ dt on the plant with friction (10 kHz)."""
    T = 1e-4
    pf = with_friction(P, FRICTION)
    r = _run(None, pf, T=T, span=(0.0, 2.0))
    q, qd, th, thd = r.x.T
    E = (0.5 * P.J_l * qd ** 2 + 0.5 * P.J_m * thd ** 2 + 0.5 * P.K * (th - q) ** 2
         + P.Mgl * (1 - np.cos(q)))
    work = np.sum(r.tau[:-1] * np.diff(th))                 # τ held over each sample: exact
    p_f = FRICTION.torque(thd) * thd
    lost = np.sum(0.5 * (p_f[1:] + p_f[:-1]) * np.diff(r.t))
    assert lost > 0.05 * work                               # friction matters here
    assert abs((E[-1] - E[0]) - (work - lost)) <= 1e-4 * work
    r0 = _run(None, P, T=T, span=(0.0, 2.0), solver="digital")
    assert np.max(np.abs(r.x[:, 2] - r0.x[:, 2])) > 1e-4    # the plant changed


def test_friction_plant_replayed_by_scipy():
    """The recorded torques replayed open loop through scipy on the numpy friction model."""
    from scipy.integrate import solve_ivp

    T = 5e-4
    pf = with_friction(P, FRICTION)
    r = _run(None, pf, T=T, span=(0.0, 0.3))

    def f(_t, x, tau):
        q, qd, th, thd = x
        spring = P.K * (th - q)
        return [qd, (spring - P.Mgl * np.sin(q)) / P.J_l, thd,
                (tau - spring - float(FRICTION.torque(thd))) / P.J_m]

    x = r.x[0].copy()
    for k in range(r.t.size - 1):
        x = solve_ivp(f, (r.t[k], r.t[k + 1]), x, args=(r.tau[k],), rtol=1e-11,
                      atol=1e-13).y[:, -1]
        if k % 100 == 0 or k == r.t.size - 2:
            # the kernel's RK4 step across the tanh knee at θ̇ ≈ 0 (v_t = 5e-3 rad/s) is
            # accurate to ~5e-7 rad/s (measured at the first sample); elsewhere ~1e-10
            np.testing.assert_allclose(x, r.x[k + 1], rtol=0, atol=2e-6)
            if k > 0:
                np.testing.assert_allclose(x, r.x[k + 1], rtol=0, atol=1e-8)
        x = r.x[k + 1].copy()


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize("kw, match", [
    ({"delay_samples": -1}, "delay_samples"), ({"delay_samples": 1.5}, "1.5"),
    ({"motor_counts": 0}, "motor_counts"), ({"link_counts": -4}, "-4"),
    ({"motor_counts": 100.5}, "100.5"), ({"noise_std": -1e-3}, "noise_std"),
    ({"torque_limit": 0.0}, "torque_limit"), ({"sensing": "link"}, "sensing"),
])
def test_bad_interface_values_name_the_value(kw, match):
    with pytest.raises(InterfaceError, match=match):
        DigitalInterface(**kw)
    assert issubclass(InterfaceError, ValueError)


def test_bad_observer_and_friction_and_sample_time():
    with pytest.raises(ObserverPoleError, match="right half-plane"):
        LuenbergerObserver(poles=(5.0, -2.0, -3.0, -4.0))
    with pytest.raises(ObserverPoleError, match="distinct"):
        NonlinearObserver(poles=(-2.0, -2.0, -3.0, -4.0))
    with pytest.raises(FrictionError, match="-1"):
        JointFriction(coulomb=-1.0)
    with pytest.raises(FrictionError, match="static"):
        JointFriction(coulomb=2.0, static=1.0)
    with pytest.raises(InvalidParameterError, match="sample_time"):
        _run(DigitalInterface(delay_samples=1), T=4.0, span=(0.0, 3.0))


@pytest.mark.parametrize("args, match", [
    (["--rates", "0"], "must be > 0 kHz, got 0"), (["--bits", "0"], "bits must be"),
    (["--delays", "-1"], "delay_samples must be >= 0"),
    (["--sensing", "link"], "'link' is not a sensing mode"),
])
def test_cli_bad_input_exit_2_one_line(args, match):
    p = subprocess.run([sys.executable, "-m", "flexjoint", "digital", *args],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and match in lines[0], p.stderr


# ------------------------------------------------------------------ the study
def test_study_small_grid_answers_are_consistent():
    from flexjoint.studies.digital import _pareto, run_digital_study

    s = run_digital_study(grid={"rate_hz": (1000.0, 2000.0), "delay": (1,), "bits": (12, 20),
                                "sensing": ("full", "motor+observer"), "friction": ("off",)},
                          duration=3.5)
    assert len(s.rows) == 2 * 1 * 2 * 2
    lines = s.answers()
    assert len(lines) == 2 and all("1-sample delay" in ln for ln in lines)
    for r in s.rows:
        within = all(abs(r[k] - s.continuous[k]) <= 0.1 * abs(s.continuous[k])
                     for k in ("convergence_time_s", "residual_rad", "peak_torque_Nm")
                     ) and not r["diverged"]
        assert r["passes"] == within
    # the rows are simulation.reduce's metrics: one row replayed as a full run, reduced apart
    from flexjoint.simulation.reduce import METRICS, Reduce, reduce_result

    r = s.find(rate_hz=2000.0, bits=12, sensing="motor+observer")
    c = LAW.with_sample_time(5e-4).with_interface(DigitalInterface.encoders(
        12, delay_samples=1, sensing="motor+observer", observer=NonlinearObserver()))
    full = simulate(P, c, REF, (0.0, 3.5), model=P)
    ref_m = reduce_result(full, Reduce(METRICS, tol=1e-3, t_f=REF.t_f))
    for k in METRICS:
        assert r[k] == pytest.approx(float(ref_m[k]), rel=1e-12, abs=0.0), k
    # the Pareto set: every combination above a front point passes
    passes = {(1.0, 12): False, (1.0, 14): True, (2.0, 12): True, (2.0, 14): True}
    assert _pareto(passes, [1.0, 2.0], [12, 14]) == [(1.0, 14), (2.0, 12)]
    assert _pareto({(1.0, 12): False}, [1.0], [12]) == []


# ------------------------------------------------------------------ arms (planar2)
@pytest.fixture(scope="module")
def planar2():
    from flexjoint.control import FixedTimeNTSMC
    from flexjoint.control.fixed_time import ARM_XI
    from flexjoint.models.arm import ElasticJointArm
    from flexjoint.trajectories.arm_feedforward import ArmMotorReference
    from flexjoint.trajectories.joint_space import joint_plan

    arm = ElasticJointArm.from_robot("planar2")
    start, goal = np.radians([0.0, 0.0]), np.radians([60.0, -30.0])
    ref = ArmMotorReference(arm, joint_plan("flat9", start, goal, 1.5), "exact")
    return arm, ref, arm.rest_state(start), FixedTimeNTSMC(xi=ARM_XI)


def test_arm_ideal_interface_equals_arm_compiled_rk4(planar2):
    arm, ref, x0, law = planar2
    a = simulate(arm, law, ref, (0.0, 2.0), model=arm, x0=x0, solver="arm-compiled-rk4")
    b = simulate(arm, law.with_interface(DigitalInterface()), ref, (0.0, 2.0), model=arm,
                 x0=x0, solver="digital")
    np.testing.assert_allclose(b.x, a.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.tau, a.tau, rtol=0, atol=1e-12 * np.abs(a.tau).max())


def test_arm_chain_quantises_delays_and_friction_is_modelled(planar2):
    from flexjoint.models.friction import FrictionArm

    arm, ref, x0, law = planar2
    iface = DigitalInterface(motor_counts=2 ** 12, link_counts=2 ** 10, delay_samples=2)
    r = simulate(arm, law.with_interface(iface), ref, (0.0, 1.0), model=arm, x0=x0)
    assert r.metadata["integrator"] == "digital"
    assert np.all(r.tau[:2] == 0.0) and np.any(r.tau[2] != 0.0)
    for meas, true, counts in ((r.signals["theta_hat"], r.x[:, 4:6], 2 ** 12),
                               (r.signals["q_hat"], r.x[:, 0:2], 2 ** 10)):
        d = 2 * math.pi / counts
        assert np.abs(meas - true).max() <= 0.5 * d * (1 + 1e-12)
    fa = with_friction(arm, JointFriction(viscous=0.01, coulomb=0.2, static=0.3))
    assert isinstance(fa, FrictionArm)
    with pytest.raises(InvalidParameterError, match="digital"):
        simulate(fa, law, ref, (0.0, 1.0), model=arm, x0=x0, solver="arm-compiled-rk4")
    rf = simulate(fa, law, ref, (0.0, 1.0), model=arm, x0=x0)
    r0 = simulate(arm, law, ref, (0.0, 1.0), model=arm, x0=x0)
    assert rf.metadata["integrator"] == "digital"
    assert np.max(np.abs(rf.x[:, 4:6] - r0.x[:, 4:6])) > 1e-4      # the plant changed


def test_arm_observer_exact_from_rest_and_converging_from_an_offset(planar2):
    arm, ref, x0, law = planar2
    obs = NonlinearObserver(scale=3.0)
    c = law.with_interface(sensing="motor+observer", observer=obs)
    r = simulate(arm, c, ref, (0.0, 1.0), model=arm, x0=x0)
    rec = r.metadata["integrator_stats"]["digital"]["observer"]
    assert len(rec["gain_M"]) == 8 and rec["decay_rate_1_s"] > 0
    np.testing.assert_allclose(r.signals["q_hat"], r.x[:, :2], atol=1e-9)
    x1 = x0.copy()
    x1[:2] += 0.01                                   # links 0.01 rad off, motors as before
    r = simulate(arm, c, ref, (0.0, 1.0), model=arm, x0=x1)
    err = np.abs(r.signals["q_hat"] - r.x[:, :2]).max(axis=1)
    assert err[0] > 5e-3
    w = (r.t > 0.03) & (r.t < 0.1)          # after the transient (non-normal: 20 ms)
    slope = np.polyfit(r.t[w], np.log(err[w]), 1)[0]
    rate = rec["decay_rate_1_s"]
    assert abs(-slope - rate) <= 0.15 * rate, (slope, rate)     # measured 330 vs 315 1/s


def _arm_estimate_error(r):
    est = np.concatenate([r.signals["q_hat"], r.signals["theta_hat"],
                          r.signals["theta_dot_hat"]], axis=1)
    return r.x[:, [0, 1, 4, 5, 6, 7]] - est              # q, θ, θ̇ of both joints


def test_arm_luenberger_error_decays_at_the_rate_its_poles_promise(planar2):
    """The arm held at rest (a plan from the start to itself), links 1e-4 rad off: the
    estimation error follows ((I − MC)Φ)^k e0 of the linearisation (the arm stays within
    1e-4 rad of the pose, so the model is linear to ~1e-8 rad) and decays at the slowest
    pole's rate."""
    from flexjoint.trajectories.arm_feedforward import ArmMotorReference
    from flexjoint.trajectories.joint_space import joint_plan

    arm, _ref, x0, law = planar2
    hold = ArmMotorReference(arm, joint_plan("flat9", np.zeros(2), np.zeros(2), 1.5), "exact")
    obs = LuenbergerObserver(scale=3.0)
    x1 = x0.copy()
    x1[:2] += 1e-4
    c = law.with_interface(sensing="motor+observer", observer=obs)
    r = simulate(arm, c, hold, (0.0, 0.08), model=arm, x0=x1)
    rec = r.metadata["integrator_stats"]["digital"]
    assert rec["interface"]["observer"]["kind"] == "luenberger"
    des = obs.design_arm(arm, np.zeros(2), 5e-4)
    assert abs(des.decay_rate - rec["observer"]["decay_rate_1_s"]) < 1e-12
    assert np.all(np.abs(np.linalg.eigvals(des.error_matrix)) < 1.0)
    err = _arm_estimate_error(r)
    G = des.error_matrix
    e = x1[:8] - x0[:8]                 # the estimate starts at rest on the motor reading: x0
    pred = []
    for _ in range(r.t.size):
        pred.append(e[[0, 1, 4, 5, 6, 7]])
        e = G @ e
    np.testing.assert_allclose(err, np.array(pred), atol=1e-3 * 1e-4)
    n = np.linalg.norm(err, axis=1)
    w = (r.t >= 0.02) & (r.t <= 0.06)
    slope = np.polyfit(r.t[w], np.log(n[w]), 1)[0]
    assert abs(slope + des.decay_rate) <= 0.1 * des.decay_rate, (slope, des.decay_rate)


def test_arm_luenberger_loop_approaches_full_state_as_poles_move_left(planar2):
    """The planar2 move with links 0.01 rad off at the start: the Luenberger loop's IAE,
    peak |e1| and peak torque approach the full-state loop's as the poles move left (the
    residual vibration is the undamped initial offset's, the same in every loop)."""
    from flexjoint.simulation.reduce import reduce_result

    arm, ref, x0, law = planar2
    x1 = x0.copy()
    x1[:2] += 0.01
    keys = ("iae_rad_s", "max_error_rad", "peak_torque_Nm")
    full = reduce_result(simulate(arm, law.with_interface(DigitalInterface()), ref, (0.0, 2.0),
                                  model=arm, x0=x1, solver="digital"))
    gaps = []
    for scale in (2.0, 4.0, 8.0):
        c = law.with_interface(sensing="motor+observer", observer=LuenbergerObserver(scale=scale))
        m = reduce_result(simulate(arm, c, ref, (0.0, 2.0), model=arm, x0=x1))
        gaps.append([abs(float(m[k] - full[k])) / abs(float(full[k])) for k in keys])
    gaps = np.array(gaps)
    assert np.all(np.isfinite(gaps)) and np.all(np.diff(gaps, axis=0) < 0), gaps


def test_cli_digital_small_grid_writes_tables_and_figures(tmp_path):
    import json

    p = subprocess.run([sys.executable, "-m", "flexjoint", "digital", "--rates", "1,2",
                        "--delays", "0", "--bits", "20", "--sensing", "full",
                        "--friction", "off,on", "--out", str(tmp_path), "--json"],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    data = json.loads(p.stdout)
    assert set(data) == {"single", "planar2", "figures"}
    assert len(data["single"]["rows"]) == 4 and len(data["planar2"]["rows"]) == 4
    assert all(len(v["answers"]) == 2 for k, v in data.items() if k != "figures")
    for name in ("digital_table.md", "digital_planar2_table.md", "digital_rate.png",
                 "digital_planar2_friction.png"):
        assert (tmp_path / name).stat().st_size > 0
    q = subprocess.run([sys.executable, "-m", "flexjoint", "digital", "--scenario", "planar2",
                        "--friction", "maybe"], capture_output=True, text=True, timeout=120)
    assert q.returncode == 2 and len(q.stderr.strip().splitlines()) == 1, q.stderr


# ------------------------------------------------------------------ the report's section
def test_report_section_of_a_small_fast_summary():
    import json

    from flexjoint.experiments.digital import FULL_COMMAND, digital_summary, study_from_dict
    from flexjoint.presentation.report_digital import digital_section

    d = digital_summary(grid={"rate_hz": (1000.0, 2000.0), "delay": (1,), "bits": (12, 17),
                              "sensing": ("motor+observer",), "friction": ("off",)},
                        planar2_grid={"rate_hz": (2000.0,), "delay": (0,), "bits": (17, 20),
                                      "sensing": ("full",), "friction": ("off",)})
    json.dumps(d, allow_nan=False)                  # the reproduction's summary is finite
    st = study_from_dict(d["single"])
    assert len(st.rows) == 4 and st.answers() == d["single"]["answers"]
    sec = digital_section(d)
    text = " ".join(sec["paragraphs"])
    assert FULL_COMMAND in text
    for a in d["single"]["answers"] + d["planar2"]["answers"]:
        assert a.split(": ", 1)[1] in text
    assert len(sec["table"]["rows"]) == 4 + 2
    assert len(sec["figures"]) == 2 and all(len(f["b64"]) > 1000 for f in sec["figures"])
    assert digital_section({"error": "boom"})["paragraphs"] == ["Not available: boom"]
    # the reproduction's form has no wall-clock times (its summary.json is byte-identical)
    grid = {"rate_hz": (1000.0,), "delay": (0,), "bits": (17,), "sensing": ("full",),
            "friction": ("off",)}
    a, b = (json.dumps(digital_summary(grid=grid, planar2_grid=grid, timed=False),
                       sort_keys=True) for _ in range(2))
    assert a == b and "wall_time_s" not in a and "seconds" not in a
    digital_section(json.loads(a))
