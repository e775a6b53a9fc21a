"""Modes and residual vibration of arm plans, payload scaling, PSO arm planners (issue 12).

Independent references: the single-joint closed forms (``sqrt((K + Mgl cos q)/J_l)``,
:func:`flexjoint.analysis.vibration.residual_vibration`), the hand-written linearisation of a
PD loop, pinocchio on a URDF with the payload written into the file, scipy integration of the
ideal-motor model, and the nonlinear compiled simulation for the modal estimate.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import flexjoint as fj
from flexjoint.analysis.arm_vibration import (
    closed_loop_modes,
    modal_residual,
    modes_along_path,
    perturbed_arm,
    simulated_residual,
)
from flexjoint.analysis.vibration import residual_vibration
from flexjoint.control.pd_gravity import PDGravity
from flexjoint.errors import InvalidParameterError
from flexjoint.models.arm import ElasticJointArm, robot_data_dir
from flexjoint.models.links import Planar2Links, SingleLink, URDFLinks, planar2_urdf
from flexjoint.optimize.arm_problem import ArmMove, ArmPlan
from flexjoint.trajectories.arm_feedforward import ArmMotorReference
from flexjoint.trajectories.joint_space import joint_plan
from flexjoint.trajectories.polynomial import HOTP

pytest.importorskip("pinocchio")


@pytest.fixture(scope="module")
def planar2():
    return ElasticJointArm.from_robot("planar2")


def _static(arm, lp, name="plan"):
    return ArmPlan(name=name, link_plan=lp, motor_reference=ArmMotorReference(arm, lp, "static"),
                   duration_s=lp.t_f)


# ------------------------------------------------------------------------------------ modes
def test_single_joint_modes_along_path_closed_form():
    p = fj.JointParams.paper()
    arm = ElasticJointArm.single_joint(p)
    lp = joint_plan("quintic", [0.1], [1.4], 2.0)
    pm = modes_along_path(arm, lp, n=17)
    expected = np.sqrt((p.K + p.Mgl * np.cos(pm.q[:, 0])) / p.J_l) / (2 * np.pi)
    np.testing.assert_allclose(pm.frequencies_hz[:, 0], expected, rtol=1e-13)
    np.testing.assert_allclose(pm.shapes[:, 0, 0], 1.0 / math.sqrt(p.J_l), rtol=1e-13)
    assert pm.stable.all() and pm.t[0] == 0.0 and pm.t[-1] == 2.0
    json.dumps(pm.to_dict())


def test_planar2_modes_along_path_vary_and_match_pointwise(planar2):
    lp = joint_plan("quintic", [0.0, 0.0], np.radians([60.0, -30.0]), 1.5)
    pm = modes_along_path(planar2, lp, t=[0.0, 0.75, 1.5])
    for j in range(3):
        ref = fj.analysis.modes.held_motor_modes(planar2, pm.q[j])
        np.testing.assert_allclose(pm.frequencies_hz[j], ref.frequencies_hz, rtol=1e-13)
    assert pm.variation[1] > 0.1          # the second mode drops by > 10 % over the move


def test_closed_loop_pd_single_joint_against_hand_linearisation():
    p = fj.JointParams.paper()
    arm = ElasticJointArm.single_joint(p)
    q = 0.7
    kp, kd = 300.0, 40.0
    ctrl = PDGravity.for_arm(arm, [q], kp=kp, kd=kd)
    res = closed_loop_modes(arm, [q], ctrl)
    assert res.linearizable and res.stable
    K, B, J, c = p.K, p.J_m, p.J_l, p.Mgl * math.cos(q)
    A = np.array([[0.0, 1.0, 0.0, 0.0],
                  [-(K + c) / J, 0.0, K / J, 0.0],
                  [0.0, 0.0, 0.0, 1.0],
                  [K / B, 0.0, -(K + kp) / B, -kd / B]])
    np.testing.assert_allclose(res.jacobian, A, rtol=1e-7, atol=1e-7)
    lam = np.linalg.eigvals(A)
    lam = lam[lam.imag > 0]
    lam = lam[np.argsort(lam.imag)]
    np.testing.assert_allclose(res.frequencies_hz, lam.imag / (2 * np.pi), rtol=1e-7)
    np.testing.assert_allclose(res.damping_ratios, -lam.real / np.abs(lam), rtol=1e-6)
    json.dumps(res.to_dict())


def _goal_pose(robot):
    """The arm and the goal pose of the issue's move on it [rad]."""
    if robot == "ur5":
        pytest.importorskip("pinocchio")
        q = np.radians([30.0, -60.0, 60.0, -90.0, -90.0, 0.0])
    else:
        q = np.radians([60.0, -30.0])
    return ElasticJointArm.from_robot(robot), q


@pytest.mark.parametrize("robot", ["planar2", "ur5"])
def test_closed_loop_modes_of_the_motor_pd_match_the_textbook_linear_model(robot):
    """The pd-feedforward loop linearised by finite differences of the nonlinear closed loop
    against the hand-built linear model in (q, θ): mass diag(M, B), stiffness
    [[K + G, −K], [−K, K + K_p]], damping diag(0, K_d) (independent: no controller code).
    The link modes are the lowest n pairs and lie below the held-motor ones (the PD spring in
    series with the joint)."""
    from flexjoint.control.pd_feedforward import MotorPDFeedforward

    arm, q = _goal_pose(robot)
    res = closed_loop_modes(arm, q, "pd-feedforward")
    c = MotorPDFeedforward.for_arm(arm)
    n = arm.n_joints
    M = np.asarray(arm.links.mass_matrix(q), dtype=float)
    G = np.asarray(arm.links.gravity_jacobian(q), dtype=float)
    K, B = np.diag(arm.K), np.diag(arm.B)
    mass = np.block([[M, np.zeros((n, n))], [np.zeros((n, n)), B]])
    stiff = np.block([[K + 0.5 * (G + G.T), -K], [-K, K + np.diag(c.kp)]])
    damp = np.block([[np.zeros((n, n)), np.zeros((n, n))], [np.zeros((n, n)), np.diag(c.kd)]])
    A = np.block([[np.zeros((2 * n, 2 * n)), np.eye(2 * n)],
                  [-np.linalg.solve(mass, stiff), -np.linalg.solve(mass, damp)]])
    lam = np.linalg.eigvals(A)
    lam = lam[lam.imag > 0]
    lam = lam[np.argsort(lam.imag)]
    assert res.linearizable and res.stable
    np.testing.assert_allclose(res.frequencies_hz, lam.imag / (2 * np.pi), rtol=1e-6)
    np.testing.assert_allclose(res.damping_ratios, -lam.real / np.abs(lam), rtol=1e-4,
                               atol=1e-6)
    held = fj.analysis.modes.held_motor_modes(arm, q).frequencies_hz
    assert np.all(res.frequencies_hz[:3 if n > 3 else n] < held[:3 if n > 3 else n])


@pytest.mark.parametrize("name", ["fixed-time", "finite-time"])
def test_closed_loop_fractional_laws_are_not_linearisable(planar2, name):
    res = closed_loop_modes(planar2, np.radians([60.0, -30.0]), name)
    assert not res.linearizable
    assert res.frequencies_hz is None and res.eigenvalues is None and res.stable is None
    assert "no linearisation" in res.message
    np.testing.assert_allclose(res.held_motor_hz,
                               fj.analysis.modes.held_motor_modes(
                                   planar2, np.radians([60.0, -30.0])).frequencies_hz)


def test_closed_loop_rejects_a_pose_that_is_not_an_equilibrium(planar2):
    ctrl = PDGravity.for_arm(planar2, [0.0, 0.0])
    with pytest.raises(InvalidParameterError, match="not a rest equilibrium"):
        closed_loop_modes(planar2, [0.5, 0.2], ctrl)
    with pytest.raises(InvalidParameterError, match="open-loop"):
        closed_loop_modes(planar2, [0.5, 0.2], "open-loop")


# ------------------------------------------------------------------------ residual vibration
@pytest.mark.parametrize("modes", ["adiabatic", "frozen", "linear"])
def test_modal_estimate_of_one_joint_is_the_closed_form(modes):
    p = fj.JointParams(K=120.0, J_m=10.0, J_l=8.0, Mgl=0.0)
    arm = ElasticJointArm.single_joint(p)
    tr = HOTP(0.37, 2.4, 0.2, 1.1)
    lp = fj.trajectories.joint_space.JointSpacePlan([tr])
    plan = _static(arm, lp)
    expected = residual_vibration(tr, p)
    bound = modal_residual(arm, plan, method="bound", modes=modes)
    assert bound.residual_rad == pytest.approx(expected.rad, rel=1e-9)
    window = modal_residual(arm, plan, modes=modes)
    assert window.residual_rad == pytest.approx(expected.rad, rel=1e-5)


@pytest.mark.slow
@pytest.mark.parametrize("deg", [5.0, 30.0])
def test_modal_estimate_matches_simulation_on_planar2(planar2, deg):
    goal = np.radians([deg, -deg / 2])
    for fam in ("quintic", "hotp"):
        plan = _static(planar2, joint_plan(fam, [0.0, 0.0], goal, 1.5, eps6=0.5))
        sim = simulated_residual(planar2, plan, rtol=1e-11, atol=1e-13, sample_time=0.0)
        est = modal_residual(planar2, plan)
        # measured: within 0.4 % up to 30° (docs/arm-modes.md); tolerance 2 %
        assert est.residual_rad == pytest.approx(sim.residual_rad, rel=0.02)
        np.testing.assert_allclose(est.per_joint_rad, sim.per_joint_rad, rtol=0.03)
    # the goal-frozen estimate misses the phase accumulated along the path
    frozen = modal_residual(planar2, plan, modes="frozen")
    assert abs(frozen.residual_rad / sim.residual_rad - 1.0) > 0.05


def test_simulated_fit_recovers_the_modal_contributions(planar2):
    plan = _static(planar2, joint_plan("quintic", [0.0, 0.0], np.radians([2.0, -1.0]), 0.8))
    sim = simulated_residual(planar2, plan, rtol=1e-11, atol=1e-13, fit_modes=True,
                             sample_time=0.0)
    est = modal_residual(planar2, plan)
    A = sim.info["contributions"]
    B = est.info["contributions"]
    # same complex amplitudes per joint and mode (phase convention e^{iωt}, absolute time)
    np.testing.assert_allclose(np.abs(A), np.abs(B), rtol=0.01, atol=1e-3 * np.abs(B).max())
    big = np.abs(B) > 0.1 * np.abs(B).max()
    np.testing.assert_allclose(np.angle(A[big] / B[big]), 0.0, atol=0.02)


@pytest.mark.slow
def test_ideal_motor_compiled_equals_scipy_on_a_stiffness_change(planar2):
    from flexjoint.analysis import arm_vibration as av

    plan = _static(planar2, joint_plan("quintic", [0.0, 0.0], np.radians([20.0, -10.0]), 1.0))
    soft = perturbed_arm(planar2, stiffness_scale=0.8)
    fast = simulated_residual(planar2, plan, arm=soft, controller="ideal-motor", sample_time=0.0,
                              settle=0.5,
                              rtol=1e-11, atol=1e-13)
    assert "ideal motor" in fast.info["backend"] and "arm-compiled" in fast.info["backend"]
    t = np.linspace(0.0, 1.5, 1501)
    q0 = av._link_equilibrium(soft, planar2.static_motor_angle(np.zeros(2)), np.zeros(2))
    x0 = np.concatenate([q0, np.zeros(2)])
    x, _tau, _ = av._ideal_motor(soft, planar2, plan.motor_reference, "none", x0, t, 1e-11,
                                 1e-13)
    dev = x[1000:, :2] - np.radians([20.0, -10.0])
    ref = 0.5 * (dev.max(axis=0) - dev.min(axis=0))
    np.testing.assert_allclose(fast.per_joint_rad, ref, rtol=1e-6)
    json.dumps(fast.to_dict())


def test_residual_input_errors(planar2):
    plan = _static(planar2, joint_plan("quintic", [0.0, 0.0], [0.3, 0.1], 1.0))
    with pytest.raises(InvalidParameterError, match="method"):
        modal_residual(planar2, plan, method="peak")
    with pytest.raises(InvalidParameterError, match="modes"):
        modal_residual(planar2, plan, modes="exact")
    with pytest.raises(InvalidParameterError, match="ArmPlan"):
        simulated_residual(planar2, object())
    with pytest.raises(InvalidParameterError, match="controller"):
        simulated_residual(planar2, plan, controller="bang-bang")
    with pytest.raises(InvalidParameterError, match="pose"):
        modal_residual(planar2, plan, pose=[0.0])


# ---------------------------------------------------------------------------- perturbations
def test_perturbed_arm_scales_stiffness_and_payload(planar2):
    assert perturbed_arm(planar2) is planar2
    p = perturbed_arm(planar2, stiffness_scale=0.8, payload_scale=1.5)
    np.testing.assert_allclose(p.K, 0.8 * planar2.K)
    assert p.links.m2 == pytest.approx(1.5) and p.links.m1 == planar2.links.m1
    assert "K×0.8" in p.name and "payload×1.5" in p.name
    np.testing.assert_allclose(planar2.K, [200.0, 100.0])      # unchanged
    with pytest.raises(InvalidParameterError, match="stiffness_scale"):
        perturbed_arm(planar2, stiffness_scale=0.0)
    sl = SingleLink(J_l=8.0, Mgl=10.0).with_payload_scale(2.0)
    assert (sl.J_l, sl.Mgl) == (16.0, 20.0)


def test_payload_scaling_against_pinocchio_on_the_written_urdf(tmp_path):
    scaled = Planar2Links().with_payload_scale(1.5)
    path = tmp_path / "heavy.urdf"
    path.write_text(planar2_urdf(2.0, 1.5, 0.5, 0.4), encoding="utf-8")
    written = URDFLinks(path)                                # payload written into the file
    scaled_pin = URDFLinks(robot_data_dir() / "planar2.urdf").with_payload_scale(1.5)
    rng = np.random.default_rng(3)
    for q in rng.uniform(-2.0, 2.0, (4, 2)):
        # the URDF's 1e-9 placeholder inertias are scaled too: tolerance 1e-8
        np.testing.assert_allclose(scaled_pin.mass_matrix(q), written.mass_matrix(q),
                                   rtol=1e-8, atol=1e-8)
        np.testing.assert_allclose(scaled_pin.mass_matrix(q), scaled.mass_matrix(q),
                                   rtol=1e-7, atol=1e-8)
        np.testing.assert_allclose(scaled_pin.gravity(q), scaled.gravity(q), rtol=1e-12,
                                   atol=1e-12)
    assert scaled_pin.payload_scale == 1.5 and "payload_scale=1.5" in repr(scaled_pin)
    import pickle

    again = pickle.loads(pickle.dumps(scaled_pin))
    np.testing.assert_allclose(again.mass_matrix([0.3, 0.2]), scaled_pin.mass_matrix([0.3, 0.2]))


def test_ur5_payload_scales_the_last_body_only():
    ur5 = ElasticJointArm.from_robot("ur5")
    heavy = perturbed_arm(ur5, payload_scale=1.5)
    m0, m1 = ur5.links.model.inertias, heavy.links.model.inertias
    last = ur5.links.model.njoints - 1
    assert m1[last].mass == pytest.approx(1.5 * m0[last].mass)
    np.testing.assert_allclose(np.array(m1[last].inertia), 1.5 * np.array(m0[last].inertia))
    np.testing.assert_allclose(np.array(m1[last].lever), np.array(m0[last].lever))
    for i in range(1, last):
        assert m1[i].mass == m0[i].mass


# ---------------------------------------------------------------------------------- planners
@pytest.mark.slow
def test_hotp_pso_beats_the_quintic_by_simulation(planar2):
    from flexjoint.control.fixed_time import ARM_XI
    from flexjoint.optimize.arm_pso import plan_hotp_pso

    # the continuous loop (the modal objective's model); at 2 kHz the verified residuals are
    # 1.0e-3 (PSO) vs 1.4e-3 rad (quintic): the hold's own residual dominates the plan's
    ctrl = fj.FixedTimeNTSMC(xi=ARM_XI, sample_time=0.0)
    move = ArmMove(planar2, [0.0, 0.0], np.radians([60.0, -30.0]), t_f=1.5,
                   controller="fixed-time")
    quintic = _static(planar2, joint_plan("quintic", move.start, move.goal, 1.5))
    q_res = simulated_residual(move, quintic, controller=ctrl).residual_rad
    plan = plan_hotp_pso(move, seed=0, n_particles=8, iterations=6, refine=False,
                         controller=ctrl)
    assert plan.name == "hotp-pso" and plan.info["seed"] == 0
    assert plan.duration_s <= 1.5 + 1e-12
    sim = plan.info["simulated_residual_rad"]
    assert sim == pytest.approx(simulated_residual(move, plan, controller=ctrl).residual_rad,
                                rel=1e-6)
    assert sim < q_res / 20.0, (sim, q_res)
    assert "modal_residual_rad" in plan.info and plan.info["pso"]["n_evaluations"] == 8 * 7


def test_pso_planner_reports_non_convergence(planar2):
    from flexjoint.optimize.arm_pso import plan_hotp_pso

    move = ArmMove(planar2, [0.0, 0.0], np.radians([60.0, -30.0]), t_f=1.5,
                   controller="fixed-time")
    plan = plan_hotp_pso(move, seed=1, n_particles=4, iterations=4, ftol=1e-12, polish=False,
                         refine=False, verify=False)
    assert not plan.success and "did not converge" in plan.message


def test_robust_family_and_band():
    from flexjoint.optimize.arm_pso import band_scenarios, robust_family_coefficients
    from flexjoint.trajectories.polynomial import hotp_coefficients

    np.testing.assert_allclose(robust_family_coefficients([0.7])[:7], hotp_coefficients(0.7))
    c = robust_family_coefficients([1.0, -2.0, 3.0, 0.5])
    tr = fj.PolynomialTrajectory(c, 1.0, 0.0, 1.0)
    ends = tr.evaluate(np.array([0.0, 1.0]), 2)
    np.testing.assert_allclose(ends, [[0.0, 1.0], [0.0, 0.0], [0.0, 0.0]], atol=1e-12)
    move = ArmMove(ElasticJointArm.from_robot("planar2"), [0.0, 0.0], [0.5, 0.1])
    labels = [s[0] for s in band_scenarios(move, n_stiffness=3)]
    assert labels == ["stiffness x0.8", "stiffness x1", "stiffness x1.2", "payload x1.5"]


# ------------------------------------------------------------------------- study + figures
@pytest.mark.slow
def test_path_modes_study_and_figures(tmp_path):
    from flexjoint.experiments.arm_modes import modal_accuracy_sweep, path_modes_study
    from flexjoint.presentation.plotting.arm_modes import modal_accuracy_figure, path_modes_figure

    st = path_modes_study(n=21)
    assert st["frequencies_hz"].shape == (21, 2)
    assert st["variation"][1] == pytest.approx(0.13, abs=0.01)
    path_modes_figure(st).savefig(tmp_path / "modes.png")
    sw = modal_accuracy_sweep(moves_deg=(2.0, 20.0), families=("quintic",))
    for row in sw["rows"]:
        assert row["adiabatic_rad"] == pytest.approx(row["simulated_rad"], rel=0.02)
    modal_accuracy_figure(sw).savefig(tmp_path / "accuracy.png")
    assert (tmp_path / "accuracy.png").stat().st_size > 10_000
    # in the motor PD loop: the loop estimate within 2 % (measured <= 0.5 % at 2° and 20°),
    # the ideal-motor one far below (measured -95 %)
    sw = modal_accuracy_sweep(moves_deg=(2.0, 20.0), families=("quintic",),
                              controller="pd-feedforward")
    assert sw["estimates"] == ["adiabatic", "frozen", "ideal_adiabatic"]
    for row in sw["rows"]:
        assert row["adiabatic_rad"] == pytest.approx(row["simulated_rad"], rel=0.02)
        assert row["ideal_adiabatic_rad"] < 0.5 * row["simulated_rad"]
    modal_accuracy_figure(sw).savefig(tmp_path / "accuracy-pd.png")
    with pytest.raises(InvalidParameterError, match="controller must be"):
        modal_accuracy_sweep(controller="open-loop")


def test_compiled_urdf_backend_with_a_payload_scaled_plant():
    """The compiled chain kernel once packed ONE chain (the plant's) for the plant and the
    model's reference, wrong for a payload-scaled plant (it then declined). It now packs both
    chains: the motion must equal the numpy RK4's (which evaluates the model's reference on
    the model's links) and differ from a run whose model has the heavy payload too."""
    CONT = fj.FixedTimeNTSMC(xi=0.3, sample_time=0.0)       # the continuous loop
    pytest.importorskip("pinocchio")
    from flexjoint.models.arm import ElasticJointArm
    from flexjoint.simulation.problem import SolverOptions, build_problem
    from flexjoint.simulation.registry import get_backend
    from flexjoint.trajectories.joint_space import joint_plan

    arm = ElasticJointArm.from_robot("ur5")
    heavy = arm.perturbed(payload_scale=1.5)
    q0 = np.radians([0.0, -90.0, 90.0, -90.0, -90.0, 0.0])
    plan = joint_plan("quintic", q0, q0 + np.radians([5.0, 0, 0, 0, 0, 0]), 0.05)
    kw = dict(t_span=(0.0, 0.02), model=arm, x0=heavy.rest_state(q0), feedforward="static",
              options=SolverOptions(dt=1e-4))
    problem = build_problem(heavy, CONT, plan, **kw)
    assert get_backend("arm-compiled").supports(problem) is None
    same = build_problem(arm, CONT, plan, **{**kw, "x0": arm.rest_state(q0)})
    assert get_backend("arm-compiled").supports(same) is None
    run = dict(t_span=(0.0, 0.02), model=arm, x0=heavy.rest_state(q0), feedforward="static",
               dt=1e-4)
    a = fj.simulate(heavy, CONT, plan, solver="auto", rtol=1e-10,
                    atol=1e-12, **run)
    b = fj.simulate(heavy, CONT, plan, solver="rk4", **run)
    wrong = fj.simulate(heavy, CONT, plan, solver="auto", rtol=1e-10,
                        atol=1e-12, **{**run, "model": heavy})
    assert a.metadata["integrator"].startswith("arm-compiled")
    assert not b.metadata["integrator"].startswith("arm")
    # link angles (the kernel's reference derivatives are 5-point stencils, numpy's exact)
    d_ok = np.abs(a.x[:, :6] - b.x[:, :6]).max()
    d_wrong = np.abs(wrong.x[:, :6] - b.x[:, :6]).max()
    assert d_ok < 1e-7 and d_wrong > 100 * d_ok, (d_ok, d_wrong)


# ------------------------------------------------------- modal estimate in the motor PD loop
def _pd_move(arm, deg):
    return ArmMove(arm, np.zeros(2), np.radians([deg, -deg / 2.0]), t_f=1.5,
                   controller="pd-feedforward")


@pytest.mark.parametrize("deg", [10.0, 30.0])
@pytest.mark.parametrize("ks", [1.0, 0.8])
def test_loop_modal_estimate_matches_the_closed_loop_simulation(planar2, deg, ks):
    """The estimate with loop='pd-feedforward' against the nonlinear closed-loop simulation
    (the definition) of the quintic: within 3 % (measured <= 0.4 %); the ideal-motor estimate
    misses the loop's lower modes (measured 8-90 % off), so the check can fail."""
    from flexjoint.optimize.arm_planners import plan_quintic

    move = _pd_move(planar2, deg)
    plan = plan_quintic(move)
    true = fj.analysis.arm_vibration.perturbed_arm(planar2, stiffness_scale=ks)
    sim = simulated_residual(move, plan, arm=true).residual_rad
    est = modal_residual(true, plan, model=planar2, loop="pd-feedforward", settle=1.5)
    assert est.residual_rad == pytest.approx(sim, rel=0.03)
    ideal = modal_residual(true, plan, model=planar2, settle=1.5).residual_rad
    assert abs(ideal / sim - 1.0) > 0.05
    bound = modal_residual(true, plan, model=planar2, loop="pd-feedforward",
                           method="bound").residual_rad
    assert bound >= est.residual_rad * (1 - 1e-9)
    # the lowest oscillatory modes are the closed-loop link modes of closed_loop_modes
    cl = closed_loop_modes(planar2, move.goal, "pd-feedforward") if ks == 1.0 else None
    if cl is not None:
        np.testing.assert_allclose(est.frequencies_hz[:2], cl.frequencies_hz[:2], rtol=1e-6)


def test_loop_modal_estimate_tends_to_the_ideal_motor_one_for_a_stiff_loop(planar2):
    """As the motor PD grows stiffer than the joint spring it holds the motor on θ_d: the
    loop estimate must converge to the held-motor (ideal tracking) estimate, its error
    falling about as 1/K_p (measured 8.8 %, 0.94 %, 0.15 % at 10³, 10⁴, 10⁵ K)."""
    from flexjoint.optimize.arm_planners import plan_quintic

    plan = plan_quintic(_pd_move(planar2, 20.0))
    ideal = modal_residual(planar2, plan).residual_rad
    errors = []
    for ratio in (1e3, 1e4, 1e5):
        kp = ratio * planar2.K
        kd = 2.0 * 0.7 * np.sqrt(kp * planar2.B)
        errors.append(abs(modal_residual(planar2, plan, loop=(kp, kd)).residual_rad / ideal
                          - 1.0))
    assert errors[0] > 4.0 * errors[1] > 16.0 * errors[2]
    assert errors[2] < 5e-3


def test_loop_modal_estimate_bad_loops_are_named(planar2):
    from flexjoint.optimize.arm_planners import plan_quintic

    plan = plan_quintic(_pd_move(planar2, 20.0))
    with pytest.raises(InvalidParameterError, match="loop must be None"):
        modal_residual(planar2, plan, loop="fixed-time")
    with pytest.raises(InvalidParameterError, match="kp > 0"):
        modal_residual(planar2, plan, loop=([-1.0, 1.0], [1.0, 1.0]))
    with pytest.raises(InvalidParameterError, match="modes='linear' has no motor-loop"):
        modal_residual(planar2, plan, loop="pd-feedforward", modes="linear")


@pytest.mark.parametrize("robot", ["planar2", "ur5"])
def test_loop_link_modes_are_the_link_side_closed_loop_modes(robot):
    """loop_link_modes picks n of the 2n oscillatory pairs of the linearised loop; each must
    be an eigenvalue pair of the finite-difference closed_loop_modes (independent). The link
    modes below the motor modes (~64-77 Hz on UR5) lie below the held-motor ones (the PD
    spring in series); UR5's wrist modes above them are pushed up instead (99/167 Hz loop vs
    99/165 Hz held)."""
    from flexjoint.analysis.arm_vibration import loop_link_modes

    arm, q = _goal_pose(robot)
    f, z = loop_link_modes(arm, q)
    cl = closed_loop_modes(arm, q, "pd-feedforward")
    for fk, zk in zip(f, z, strict=True):
        k = int(np.argmin(np.abs(cl.frequencies_hz - fk)))
        assert fk == pytest.approx(cl.frequencies_hz[k], rel=1e-6)
        assert zk == pytest.approx(cl.damping_ratios[k], rel=1e-4, abs=1e-7)
    held = fj.analysis.modes.held_motor_modes(arm, q).frequencies_hz
    assert np.all(f[:3] < held[:3])
    assert np.all(z < 0.05)          # link modes: lightly damped (the motor modes: ζ ≈ 0.7)
    path = fj.analysis.arm_vibration.modes_along_path(
        arm, joint_plan("quintic", q, q + 0.1, 1.0), n=5, loop="pd-feedforward")
    assert path.loop_frequencies_hz.shape == (5, arm.n_joints)
    json.dumps(path.to_dict())


def test_polish_confirms_an_optimum_on_the_box_and_flags_an_unfinished_one():
    """The swarm's best at a bound of the box (the HOTP's |ε6| <= 10 on planar2 in the motor
    PD loop) is a converged local optimum when the polish stops on its tolerances there
    without improving; a polish cut short by its budget is not."""
    from flexjoint.optimize.arm_pso import _polish

    def vector(x):                       # minimum on the box edge x0 = 1 (unconstrained: 2)
        return np.array([x[0] - 2.0, 3.0 * (x[1] - 0.5)])

    def cost(x):
        return float(np.sum(vector(x) ** 2))

    bounds = [(-1.0, 1.0), (-1.0, 1.0)]
    x, c, info = _polish(cost, vector, np.array([1.0, 0.5]), bounds, 50)
    assert info["converged"] and not info["used"] and c == pytest.approx(1.0)
    x, c, info = _polish(cost, vector, np.array([-0.9, -0.9]), bounds, 1)
    assert not info["converged"]
    x, c, info = _polish(cost, vector, np.array([-0.9, -0.9]), bounds, 50)
    assert info["converged"] and info["used"]
    np.testing.assert_allclose(x, [1.0, 0.5], atol=1e-8)


@pytest.mark.parametrize("loop", ["pd-feedforward", None])
def test_modal_bounds_batch_equals_the_pairwise_estimate(planar2, loop):
    """The swarm's batched bound (stacked eigenproblems of all plans on all arms, two node
    counts in one batch) against modal_residual called pair by pair."""
    from flexjoint.analysis.arm_vibration import modal_bounds
    from flexjoint.optimize.arm_pso import _static_plan, robust_family_coefficients
    from flexjoint.trajectories.polynomial import PolynomialTrajectory

    move = ArmMove(planar2, np.zeros(2), np.radians([40.0, -20.0]))
    rng = np.random.default_rng(3)
    plans = []
    for i in range(3):
        eps = rng.uniform(-20.0, 20.0, (2, 2))
        tfs = rng.uniform(1.0, 1.5, 2)
        if i == 1:
            tfs[1] = tfs[0]           # one segment less: a second group of node counts
        trajs = [PolynomialTrajectory(robust_family_coefficients(eps[j]), float(tfs[j]),
                                      0.0, float(move.goal[j])) for j in range(2)]
        plans.append(_static_plan(move, trajs, "test", {}))
    arms = [planar2, perturbed_arm(planar2, stiffness_scale=0.8),
            perturbed_arm(planar2, payload_scale=1.5)]
    got, contrib = modal_bounds(arms, plans, model=planar2, settle=1.5, loop=loop,
                                panels_per_segment=10, contributions=True)
    assert got.shape == (3, 3)
    for i, plan in enumerate(plans):
        for r, a in enumerate(arms):
            ref = modal_residual(a, plan, model=planar2, method="bound", settle=1.5,
                                 loop=loop, panels_per_segment=10)
            assert got[i, r] == pytest.approx(ref.residual_rad, rel=1e-12)
            np.testing.assert_allclose(contrib[i][r], ref.info["contributions"],
                                       rtol=1e-10, atol=1e-14 * ref.residual_rad)
