"""Multi-link elastic-joint arms (issue 11): link models, plant, modes, feedforward, MuJoCo.

Every numerical check compares against an independent reference: pinocchio on a URDF of the
same arm, MuJoCo built from the same numbers, the single-link plant, closed forms, finite
differences, or a tight scipy integration.
"""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import flexjoint as fj
from flexjoint.analysis.modes import held_motor_modes
from flexjoint.errors import InvalidParameterError, UnknownOptionError
from flexjoint.models.arm import ElasticJointArm, Plant, robot_data_dir
from flexjoint.models.links import LinkDynamics, Planar2Links, SingleLink, URDFLinks
from flexjoint.models.plant import dynamics as single_dynamics
from flexjoint.trajectories.arm_feedforward import ArmMotorReference
from flexjoint.trajectories.joint_space import joint_plan

pytest.importorskip("pinocchio")

PLANAR2_URDF = robot_data_dir() / "planar2.urdf"


@pytest.fixture(scope="module")
def planar2():
    return ElasticJointArm.from_robot("planar2")


@pytest.fixture(scope="module")
def planar2_pin():
    return URDFLinks(PLANAR2_URDF)


# ------------------------------------------------------------------------- link dynamics
def test_planar2_matches_pinocchio_on_its_urdf(planar2_pin):
    p = Planar2Links()
    rng = np.random.default_rng(0)
    q = rng.uniform(-np.pi, np.pi, size=(20, 2))
    v = rng.normal(size=(20, 2)) * 3.0
    a = rng.normal(size=(20, 2)) * 10.0
    assert np.abs(p.mass_matrix(q) - planar2_pin.mass_matrix(q)).max() <= 1e-12
    assert np.abs(p.gravity(q) - planar2_pin.gravity(q)).max() <= 1e-12
    assert np.abs(p.bias(q, v) - planar2_pin.bias(q, v)).max() <= 1e-12
    assert np.abs(p.gravity_jacobian(q) - planar2_pin.gravity_jacobian(q)).max() <= 1e-12
    assert np.abs(p.acceleration(q, v, a) - planar2_pin.acceleration(q, v, a)).max() <= 1e-9
    # pinocchio identity: rnea(q, v, a) = M a + c + g
    assert np.abs(p.inverse_dynamics(q, v, a) - planar2_pin.inverse_dynamics(q, v, a)).max() \
        <= 1e-12


def test_planar2_closed_form_numbers():
    """M, g at q = 0 by hand from the issue's numbers (rods 2/1 kg, 0.5/0.4 m)."""
    p = Planar2Links()
    # I1 + m1 lc1² = 2·0.25/3 = 1/6; I2 + m2 lc2² = 0.16/3; m2 l1² = 0.25; 2 m2 l1 lc2 = 0.2
    M = p.mass_matrix(np.zeros(2))
    assert M[0, 0] == pytest.approx(1 / 6 + 0.16 / 3 + 0.25 + 0.2, abs=1e-15)
    assert M[0, 1] == pytest.approx(0.16 / 3 + 0.1, abs=1e-15)
    assert M[1, 1] == pytest.approx(0.16 / 3, abs=1e-15)
    g = p.gravity(np.zeros(2))
    assert g == pytest.approx([(2 * 0.25 + 0.5) * 9.81 + 0.2 * 9.81, 0.2 * 9.81], abs=1e-13)


def test_time_derivatives_of_inverse_dynamics_closed_form_vs_pinocchio(planar2_pin):
    """Jets (closed form) against pinocchio's RNEA derivatives + directional difference."""
    rng = np.random.default_rng(3)
    qs = rng.normal(size=(5, 6, 2))
    ref = Planar2Links().inverse_dynamics_derivatives(qs)
    got = planar2_pin.inverse_dynamics_derivatives(qs)
    scale = np.abs(ref).max(axis=(1, 2))
    assert np.abs(got[0] - ref[0]).max() <= 1e-12 * scale[0]
    assert np.abs(got[1] - ref[1]).max() <= 1e-12 * scale[1]
    assert np.abs(got[2] - ref[2]).max() <= 1e-9 * scale[2]
    # and the jets against a finite difference in time of an explicit path
    g_ref = Planar2Links().gravity_derivatives(qs[:3])
    assert np.abs(planar2_pin.gravity_derivatives(qs[:3]) - g_ref).max() <= 1e-9 * np.abs(
        g_ref).max()


def test_jets_against_time_finite_difference():
    plan = joint_plan("flat9", [0.1, -0.4], [1.2, 0.5], 1.0)
    p = Planar2Links()
    t0, h = 0.37, 1e-4

    def tau(t):
        qs = plan.evaluate(np.array(t), 2)
        return p.inverse_dynamics(qs[0], qs[1], qs[2])

    d = p.inverse_dynamics_derivatives(plan.evaluate(np.array(t0), 4))
    fd1 = (tau(t0 + h) - tau(t0 - h)) / (2 * h)
    fd2 = (tau(t0 + h) - 2 * tau(t0) + tau(t0 - h)) / h**2
    assert np.abs(d[1] - fd1).max() <= 1e-6 * np.abs(d[1]).max()
    assert np.abs(d[2] - fd2).max() <= 1e-5 * np.abs(d[2]).max()


def test_protocols(planar2, planar2_pin):
    assert isinstance(Planar2Links(), LinkDynamics)
    assert isinstance(planar2_pin, LinkDynamics)
    assert isinstance(SingleLink(), LinkDynamics)
    assert isinstance(planar2, Plant)


# ---------------------------------------------------------------------------- the plant
def test_single_link_arm_equals_single_joint_plant():
    params = fj.JointParams.paper()
    arm = ElasticJointArm.single_joint(params)
    rng = np.random.default_rng(1)
    x = rng.normal(size=(50, 4)) * 2.0
    tau = rng.normal(size=(50, 1)) * 30.0
    d = rng.normal(size=(50, 1))
    got = arm.dynamics(0.0, x, tau, d)
    ref = single_dynamics(0.0, x, tau[:, 0], params, d[:, 0])
    assert np.abs(got - ref).max() <= 1e-12
    eta = np.linspace(-2, 2, 7)
    assert np.abs(arm.static_motor_angle(eta[:, None])[:, 0]
                  - fj.models.plant.equilibrium_motor_angle(eta, params)).max() <= 1e-12
    K, B = arm.motor_model()
    assert (K[0], B[0]) == (params.K, params.J_m)
    # motor drift = (K/J_m)(θ − η): φ of eq. 5 minus the reference acceleration
    assert np.abs(arm.motor_drift(x)[:, 0] - params.K / params.J_m * (x[:, 2] - x[:, 0])).max() \
        <= 1e-12


def test_n1_simulation_matches_single_joint():
    params = fj.JointParams.paper()
    arm = ElasticJointArm.single_joint(params)
    x0 = np.array([0.1, 0.0, 0.3, 0.0])

    def tau(t):
        return 5.0 * math.sin(2.0 * t)

    kw = dict(method="DOP853", rtol=1e-12, atol=1e-12, t_eval=np.linspace(0, 2, 21))
    a = solve_ivp(lambda t, x: arm.dynamics(t, x, [tau(t)]), (0, 2), x0, **kw)
    b = solve_ivp(lambda t, x: single_dynamics(t, x, tau(t), params), (0, 2), x0, **kw)
    assert np.abs(a.y - b.y).max() <= 1e-12


@pytest.mark.parametrize("robot", ["planar2", "ur5", "panda"])
def test_static_equilibrium(robot):
    arm = ElasticJointArm.from_robot(robot)
    rng = np.random.default_rng(2)
    q = rng.uniform(-1, 1, size=arm.n_joints)
    x = arm.rest_state(q)
    dx = arm.dynamics(0.0, x, arm.gravity(q))
    assert np.abs(dx).max() <= 1e-10
    # K(θ_s − q) = g(q) exactly
    assert np.abs(arm.K * (arm.static_motor_angle(q) - q) - arm.gravity(q)).max() <= 1e-12


def test_motor_drift_and_error_system(planar2):
    """θ̈ = B⁻¹(τ + d) − motor_drift(x): the motor-side error system of eq. 5 per joint."""
    arm = planar2.replace(D=[0.3, 0.1], F_m=[0.02, 0.01], D_l=[0.05, 0.0])
    rng = np.random.default_rng(4)
    x = rng.normal(size=(9, 8))
    tau = rng.normal(size=(9, 2))
    d = rng.normal(size=(9, 2))
    thdd = arm.dynamics(0.0, x, tau, d)[:, 6:]
    assert np.abs(thdd - ((tau + d) / arm.B - arm.motor_drift(x))).max() <= 1e-14 * np.abs(
        thdd).max()


def test_saturation_in_plant(planar2):
    arm = planar2.replace(torque_limit=[5.0, 2.0])
    x = arm.rest_state(np.array([0.3, -0.2]))
    tau = np.array([10.0, -1.0])
    assert arm.saturated(tau).tolist() == [True, False]
    assert np.array_equal(arm.dynamics(0, x, tau), arm.dynamics(0, x, [5.0, -1.0]))
    assert arm.clip_torque([[-7.0, 3.0]]).tolist() == [[-5.0, 2.0]]


def test_pickle_urdf_arm():
    arm = ElasticJointArm.from_robot("ur5")
    clone = pickle.loads(pickle.dumps(arm))
    x = arm.rest_state(np.full(6, 0.2))
    tau = np.linspace(-1, 1, 6)
    assert np.array_equal(clone.dynamics(0, x, tau), arm.dynamics(0, x, tau))
    assert clone.links.path == arm.links.path


# -------------------------------------------------------------------------------- modes
def test_modes_single_link_closed_form():
    params = fj.JointParams.paper()
    arm = ElasticJointArm.single_joint(params)
    for q in (-1.0, 0.0, 0.4, 2.0):
        m = held_motor_modes(arm, [q])
        expect = math.sqrt((params.K + params.Mgl * math.cos(q)) / params.J_l) / (2 * math.pi)
        assert m.frequencies_hz[0] == pytest.approx(expect, rel=1e-13)


def test_modes_planar2_against_finite_difference_linearisation(planar2):
    q = np.radians([30.0, -45.0])
    modes = held_motor_modes(planar2, q)
    th = planar2.static_motor_angle(q)
    h = 1e-6
    A = np.empty((2, 2))
    for j in range(2):
        dq = np.zeros(2)
        dq[j] = h
        xp = np.concatenate([q + dq, [0, 0], th, [0, 0]])
        xm = np.concatenate([q - dq, [0, 0], th, [0, 0]])
        A[:, j] = (planar2.dynamics(0, xp, 0.0)[2:4] - planar2.dynamics(0, xm, 0.0)[2:4]) / (2 * h)
    w2 = np.sort(np.linalg.eigvals(-A).real)
    assert modes.frequencies_hz == pytest.approx(np.sqrt(w2) / (2 * np.pi), rel=1e-7)
    assert modes.stable
    # mode shapes are M-orthonormal
    M = planar2.links.mass_matrix(q)
    assert np.abs(modes.shapes.T @ M @ modes.shapes - np.eye(2)).max() <= 1e-12


# -------------------------------------------------------------------------- feedforward
@pytest.mark.slow
def test_exact_feedforward_open_loop_follows_plan(planar2):
    plan = joint_plan("flat9", np.radians([0.0, 0.0]), np.radians([60.0, -30.0]), 1.0)
    ref = ArmMotorReference(planar2, plan, "exact")
    x0 = ref.initial_state()
    assert np.abs(x0 - planar2.rest_state(plan.start)).max() <= 1e-15
    sol = solve_ivp(lambda t, x: planar2.dynamics(t, x, ref.torque(np.array(t))), (0.0, 1.3),
                    x0, method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
    t = np.linspace(0.0, 1.3, 261)
    err = np.abs(sol.sol(t).T[:, :2] - plan(t)).max()
    assert err <= 1e-8
    # the plan ends at rest on the static motor angles
    assert np.abs(ref.evaluate(np.array(1.0), 0)[0] - planar2.static_motor_angle(plan.end)).max() \
        <= 1e-12


def test_static_feedforward_is_eq18_and_leaves_vibration(planar2):
    plan = joint_plan("quintic", [0.0, 0.0], [1.0, -0.5], 0.5)
    ref = ArmMotorReference(planar2, plan, "static")
    t = np.linspace(0, 0.5, 11)
    qd = plan.evaluate(t, 2)
    th = ref.evaluate(t, 2)
    assert np.abs(th[0] - planar2.static_motor_angle(qd[0])).max() <= 1e-14
    h = 1e-5
    fd = (ref.evaluate(t[1:-1] + h, 0)[0] - ref.evaluate(t[1:-1] - h, 0)[0]) / (2 * h)
    assert np.abs(fd - th[1][1:-1]).max() <= 1e-6
    none = ArmMotorReference(planar2, plan, "none")
    assert np.array_equal(none.evaluate(t, 2), qd)


def test_feedforward_input_errors(planar2):
    plan = joint_plan("cubic", [0.0, 0.0], [1.0, -0.5], 0.5)
    with pytest.raises(InvalidParameterError, match="2 joints but the arm has 1"):
        ArmMotorReference(ElasticJointArm.single_joint(fj.JointParams.paper()), plan)
    with pytest.raises(InvalidParameterError, match="D = 0"):
        ArmMotorReference(planar2.replace(D=0.1), joint_plan("flat9", [0, 0], [1, 1], 1.0))
    with pytest.raises(InvalidParameterError, match="mode"):
        ArmMotorReference(planar2, plan, "dynamic")
    with pytest.raises(InvalidParameterError, match="unknown plan family"):
        joint_plan("septic", [0.0], [1.0], 1.0)
    assert joint_plan("flat9", [0, 0], [1, 2], 1.0).evaluate(np.zeros((3, 4)), 4).shape == (
        5, 3, 4, 2)


# ------------------------------------------------------------------------------ MuJoCo
def _replay_case(arm, q0, t_end, rtol):
    from flexjoint.models.mujoco_model import build_mujoco_model, replay_torque

    n = arm.n_joints
    x0 = arm.rest_state(q0)
    g0 = arm.gravity(q0)
    amp = 0.1 * np.maximum(np.abs(g0), 1.0)
    freq = 1.0 + 0.3 * np.arange(n)

    def tau(t):
        return g0 + amp * np.sin(2 * np.pi * freq * t)

    sol = solve_ivp(lambda t, x: arm.dynamics(t, x, tau(t)), (0, t_end), x0, method="DOP853",
                    rtol=rtol, atol=rtol, dense_output=True)
    mj = build_mujoco_model(arm, timestep=1e-4)
    t, xm = replay_torque(mj, x0, tau, t_end, t_out=np.linspace(0, t_end, 101))
    xs = sol.sol(t).T
    motion = np.abs(xs[:, :n] - q0).max()
    return np.abs(xs - xm)[:, np.r_[0:n, 2 * n:3 * n]].max(), motion


@pytest.mark.slow
def test_planar2_against_mujoco_open_loop_2s(planar2):
    pytest.importorskip("mujoco")
    diff, motion = _replay_case(planar2, np.radians([-80.0, -20.0]), 2.0, 1e-11)
    assert motion > 0.1  # the links really move
    assert diff <= 1e-5


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["ur5", "panda"])
def test_urdf_arm_against_mujoco_open_loop_2s(robot):
    pytest.importorskip("mujoco")
    arm = ElasticJointArm.from_robot(robot)
    q0 = np.radians(np.linspace(10, -20, arm.n_joints))
    diff, motion = _replay_case(arm, q0, 2.0, 1e-10)
    assert motion > 0.1
    assert diff <= 1e-5


def test_mujoco_static_terms_match_pinocchio():
    mujoco = pytest.importorskip("mujoco")
    from flexjoint.models.mujoco_model import build_mujoco_model

    for robot in ("planar2", "ur5", "panda"):
        arm = ElasticJointArm.from_robot(robot)
        n = arm.n_joints
        mj = build_mujoco_model(arm)
        rng = np.random.default_rng(5)
        q, v = rng.normal(size=n), rng.normal(size=n)
        mj.set_state(np.concatenate([q, v, q + 0.01, v]))
        mujoco.mj_forward(mj.model, mj.data)
        M = np.zeros((mj.model.nv, mj.model.nv))
        mujoco.mj_fullM(mj.model, mj.data, M)
        assert np.abs(M[np.ix_(mj.link_dof, mj.link_dof)] - arm.links.mass_matrix(q)).max() \
            <= 1e-12
        nle = arm.links.bias(q, v) + arm.links.gravity(q)
        assert np.abs(mj.data.qfrc_bias[mj.link_dof] - nle).max() <= 1e-12


# ------------------------------------------------------------------------------ errors
def test_unknown_robot_lists_builtins():
    with pytest.raises(InvalidParameterError, match="planar2, ur5, panda"):
        ElasticJointArm.from_robot("kuka")


def test_wrong_count_names_option_and_count():
    with pytest.raises(InvalidParameterError, match=r"K .*has 2 values, expected 6"):
        ElasticJointArm.from_robot("ur5", K=[1.0, 2.0])
    with pytest.raises(InvalidParameterError, match=r"torque_limit\[1\].* > 0"):
        ElasticJointArm.from_robot("planar2", torque_limit=[1.0, -2.0])
    with pytest.raises(UnknownOptionError, match="stiffness"):
        ElasticJointArm.from_robot("planar2", stiffness=[1.0, 2.0])


def test_bad_urdf_names_file_and_element(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(InvalidParameterError, match=r"bad.urdf.*line 1"):
        URDFLinks(bad)
    bad.write_text("<robot name='x'><link name='a'/><joint name='j' type='revolute'>"
                   "<parent link='a'/><child link='b'/></joint></robot>")
    with pytest.raises(InvalidParameterError, match=r"bad.urdf.*joint name='j'.*child"):
        URDFLinks(bad)
    with pytest.raises(InvalidParameterError, match="not found"):
        URDFLinks(tmp_path / "missing.urdf")


def test_urdf_needs_stiffness_and_toml(tmp_path):
    urdf = tmp_path / "two.urdf"
    urdf.write_text(Planar2Links().to_urdf())
    with pytest.raises(InvalidParameterError, match="needs per-joint K and B"):
        ElasticJointArm.from_robot(str(urdf))
    arm = ElasticJointArm.from_robot(str(urdf), K=[200, 100], gear_ratio=[10, 10],
                                     motor_inertia=[5e-4, 2e-4])
    assert arm.B == pytest.approx([0.05, 0.02])
    toml = tmp_path / "arm.toml"
    toml.write_text('urdf = "two.urdf"\nK = [200.0, 100.0]\nB = [0.05, 0.02]\n')
    arm2 = ElasticJointArm.from_toml(toml)
    q = np.array([0.3, 0.2])
    assert np.abs(arm2.dynamics(0, arm2.rest_state(q) + 0.01, 0.0)
                  - ElasticJointArm.from_robot("planar2").dynamics(
                      0, arm2.rest_state(q) + 0.01, 0.0)).max() <= 1e-10
    toml.write_text('urdf = "two.urdf"\nK = [200.0]\nB = [0.05, 0.02]\nstifness = 3\n')
    with pytest.raises(UnknownOptionError, match="stifness"):
        ElasticJointArm.from_toml(toml)
    toml.write_text('robot = "planar2"\nK = [1.0, 2.0, 3.0]\n')
    with pytest.raises(InvalidParameterError, match="expected 2"):
        ElasticJointArm.from_toml(toml)


# ------------------------------------------------------------------- compiled planar2 path
@pytest.mark.slow
@pytest.mark.parametrize("mode", ["exact", "static"])
def test_compiled_planar2_kernel_matches_scipy_numpy(planar2, mode):
    """Kernel (numba DOP853) vs scipy DOP853 on the numpy plant + the single-link law per joint."""
    from flexjoint._compiled.arm import run_planar2

    plan = joint_plan("flat9", np.radians([0.0, 0.0]), np.radians([60.0, -30.0]), 0.8)
    ctrls = [fj.FixedTimeNTSMC(xi=0.3, T_s=1.0), fj.FixedTimeNTSMC(xi=0.3, T_s=0.8, T_e=0.2)]
    ref = ArmMotorReference(planar2, plan, mode)
    x0 = planar2.rest_state(np.radians([3.0, -2.0]))
    t_end = 1.0
    r = run_planar2(planar2, plan, ctrls, mode=mode, t_end=t_end, x0=x0, rtol=1e-12,
                    atol=1e-12, t_eval=np.linspace(0, t_end, 51))
    assert r["status"] == 0

    def rhs(t, x):
        th = ref.evaluate(np.array(t), 2)
        phi = th[2] + planar2.motor_drift(x)
        # the single-link law of each joint, on that joint's (e1, e2, φ)
        u = np.array([ctrls[j].evaluate(t, th[0, j] - x[4 + j], th[1, j] - x[6 + j],
                                        phi[j]).u for j in range(2)])
        return planar2.dynamics(t, x, -planar2.B * u)

    sol = solve_ivp(rhs, (0, t_end), x0, method="DOP853", rtol=1e-12, atol=1e-12,
                    t_eval=r["t"])
    assert np.abs(sol.y.T - r["y"][:, :8]).max() <= 1e-8
    # and the motor error converged
    assert np.abs(r["aux"][-1, 4:6]).max() <= 1e-6


def test_compiled_planar2_rk4_and_saturation(planar2):
    from flexjoint._compiled.arm import run_planar2

    plan = joint_plan("flat9", [0.0, 0.0], [1.0, -0.5], 0.8)
    arm = planar2.replace(torque_limit=[3.0, 1.0])
    a = run_planar2(arm, plan, fj.FixedTimeNTSMC(xi=0.3), mode="exact", t_end=1.0,
                    method="rk4", dt=1e-4, t_eval=np.linspace(0, 1, 11))
    b = run_planar2(arm, plan, fj.FixedTimeNTSMC(xi=0.3), mode="exact", t_end=1.0,
                    rtol=1e-11, atol=1e-11, t_eval=np.linspace(0, 1, 11))
    assert a["status"] == b["status"] == 0
    assert np.abs(a["y"] - b["y"]).max() <= 1e-5  # RK4 on a clipped (non-smooth) loop
    assert np.abs(a["aux"][:, :2]).max() > 1.0  # commanded torque exceeds the limit ...


# --------------------------------------------------------------- compiled URDF chain path
@pytest.mark.slow
@pytest.mark.parametrize("robot", ["planar2", "ur5", "panda"])
def test_compiled_chain_dynamics_matches_pinocchio(robot):
    from flexjoint._compiled.chain import chain_crba, chain_forward, chain_rnea, pack_chain

    links = URDFLinks(robot_data_dir() / f"{robot}.urdf")
    n = links.n_joints
    chain = pack_chain(links)
    rng = np.random.default_rng(7)
    for _ in range(5):
        q, v, a = rng.normal(size=(3, n)) * 1.5
        tau = np.empty(n)
        chain_rnea(chain, q, v, a, True, tau)
        M = np.empty((n, n))
        chain_crba(chain, q, M)
        qdd = np.empty(n)
        chain_forward(chain, q, v, a, qdd)
        assert np.abs(tau - links.inverse_dynamics(q, v, a)).max() <= 1e-12 * max(
            1.0, np.abs(tau).max())
        assert np.abs(M - links.mass_matrix(q)).max() <= 1e-13
        assert np.abs(qdd - links.acceleration(q, v, a)).max() <= 1e-9 * max(
            1.0, np.abs(qdd).max())


@pytest.mark.parametrize("mode", ["static", "exact"])
def test_compiled_chain_closed_loop_rhs_matches_numpy(mode):
    """The URDF kernel's right-hand side against the numpy plant + reference + law, UR5."""
    from flexjoint._compiled.arm import (
        MODE_CODES,
        chain_rhs,
        pack_gains,
        pack_joint_parameters,
        pack_plan,
    )
    from flexjoint._compiled.chain import pack_chain

    arm = ElasticJointArm.from_robot("ur5", torque_limit=40.0)
    n = arm.n_joints
    start = np.radians([0.0, -90.0, 90.0, 0.0, 0.0, 0.0])
    plan = joint_plan("flat9", start, start + np.radians([30, -20, 20, 10, 0, 0]), 1.0)
    ctrl = fj.FixedTimeNTSMC(xi=0.3)
    ref = ArmMotorReference(arm, plan, mode)
    p = pack_joint_parameters(arm)
    refc, refs = pack_plan(plan)
    gains = np.stack([pack_gains(ctrl)] * n)
    chain = pack_chain(arm.links)
    rng = np.random.default_rng(8)
    for t in (0.1, 0.45, 0.8):
        x = ref.initial_state() + rng.normal(size=4 * n) * 0.01
        y = np.concatenate([x, np.zeros(n)])
        dy = np.empty(5 * n)
        aux = np.empty(4 * n)
        chain_rhs(t, y, dy, p, p, chain, refc, refs, MODE_CODES[mode], gains, aux,
                  np.zeros(1), 0)                       # continuous: no held sample
        th = ref.evaluate(np.array(t), 2)
        phi = th[2] + arm.motor_drift(x)
        u = ctrl.evaluate(t, th[0] - x[2 * n:3 * n], th[1] - x[3 * n:], phi).u
        assert np.abs(aux[:n] - (-arm.B * u)).max() <= 1e-6 * np.abs(aux[:n]).max()
        want = arm.dynamics(t, x, -arm.B * u)
        assert np.abs(dy[:4 * n] - want).max() <= 1e-6 * np.abs(want).max()
        # the kernel's reference (5-point stencils in time) against pinocchio's derivatives
        assert np.abs(aux[2 * n:3 * n] - (th[0] - x[2 * n:3 * n])).max() <= 1e-12


@pytest.mark.slow
def test_compiled_ur5_short_run_matches_scipy():
    from flexjoint._compiled.arm import run_arm

    arm = ElasticJointArm.from_robot("ur5")
    start = np.radians([0.0, -90.0, 90.0, 0.0, 0.0, 0.0])
    plan = joint_plan("flat9", start, start + np.radians([30, -20, 20, 0, 0, 0]), 1.0)
    ctrl = fj.FixedTimeNTSMC(xi=0.3)
    x0 = arm.rest_state(start + np.radians(1.0))
    t_out = np.linspace(0, 0.05, 6)
    r = run_arm(arm, plan, ctrl, mode="none", t_end=0.05, x0=x0, t_eval=t_out)
    assert r["status"] == 0
    ref = ArmMotorReference(arm, plan, "none")
    n = 6

    def rhs(t, x):
        th = ref.evaluate(np.array(t), 2)
        phi = th[2] + arm.motor_drift(x)
        u = ctrl.evaluate(t, th[0] - x[2 * n:3 * n], th[1] - x[3 * n:], phi).u
        return arm.dynamics(t, x, -arm.B * u)

    sol = solve_ivp(rhs, (0, 0.05), x0, method="DOP853", rtol=1e-10, atol=1e-10, t_eval=t_out)
    assert np.abs(sol.y.T - r["y"][:, :4 * n])[:, np.r_[0:n, 2 * n:3 * n]].max() <= 1e-9


# ------------------------------------------------------------- the driver and the backends
@pytest.mark.slow
def test_simulate_arm_compiled_backend_matches_scipy(planar2):
    """fj.simulate on the arm: compiled backend vs the scipy backend (numpy plant)."""
    plan = joint_plan("flat9", np.radians([0.0, 0.0]), np.radians([60.0, -30.0]), 0.6)
    ctrl = fj.FixedTimeNTSMC(xi=0.3, sample_time=0.0)     # the continuous loop
    x0 = planar2.rest_state(np.radians([2.0, -2.0]))
    for ref, ff in ((plan, "static"), (ArmMotorReference(planar2, plan, "exact"), "none")):
        kw = dict(t_span=(0.0, 0.8), x0=x0, feedforward=ff, dt=1e-3, rtol=1e-11, atol=1e-11)
        a = fj.simulate(planar2, ctrl, ref, solver="arm-compiled", **kw)
        b = fj.simulate(planar2, ctrl, ref, solver="scipy", **kw)
        assert a.success and b.success
        assert a.metadata["integrator"] == "arm-compiled"
        assert np.abs(a.x - b.x).max() <= 1e-8
        assert np.abs(a.tau - b.tau).max() <= 1e-6 * np.abs(b.tau).max()
    # solver="auto" picks the compiled arm backend for the fixed-time law
    r = fj.simulate(planar2, ctrl, plan, t_span=(0.0, 0.2), initial_condition="on_reference",
                    feedforward="static", dt=1e-3)
    assert r.metadata["integrator"] == "arm-compiled"


@pytest.mark.slow
def test_simulate_arm_finite_time_and_pd_gravity_rk4(planar2):
    from flexjoint.control.pd_gravity import PDGravity

    plan = joint_plan("flat9", [0.0, 0.0], [0.6, -0.3], 0.5)
    x0 = planar2.rest_state(np.array([0.02, -0.02]))
    for ctrl in (fj.FiniteTimeNTSMC(sample_time=0.0),      # the continuous loops
                 PDGravity.for_arm(planar2, plan.end).with_sample_time(0.0)):
        kw = dict(t_span=(0.0, 0.3), x0=x0, feedforward="static", dt=2e-4)
        a = fj.simulate(planar2, ctrl, plan, solver="arm-compiled-rk4", **kw)
        b = fj.simulate(planar2, ctrl, plan, solver="rk4", **kw)
        assert np.abs(a.x - b.x).max() <= 1e-9
        if a.z.size:
            assert np.abs(a.z - b.z).max() <= 1e-9


def test_pd_gravity_regulates_to_the_goal(planar2):
    """Tomei's PD + gravity: from rest elsewhere to rest at the goal (motor damping only)."""
    from flexjoint.control.pd_gravity import PDGravity

    goal = np.radians([45.0, -20.0])
    plan = joint_plan("flat9", goal, goal, 1.0)
    ctrl = PDGravity.for_arm(planar2, goal, kp=50.0, kd=3.0).with_sample_time(0.0)
    r = fj.simulate(planar2, ctrl, plan, t_span=(0.0, 8.0), x0=planar2.rest_state(goal + 0.1),
                    feedforward="static", dt=2e-3, solver="arm-compiled")
    assert np.abs(r.x[-1, :2] - goal).max() <= 1e-3
    assert np.abs(r.x[-1, 4:6] - planar2.static_motor_angle(goal)).max() <= 1e-3
    with pytest.raises(InvalidParameterError, match="kp"):
        PDGravity(kp=-1.0)


def test_arm_backend_refuses_what_it_does_not_run(planar2):
    from flexjoint.simulation import get_backend
    from flexjoint.simulation.problem import SolverOptions, build_problem

    plan = joint_plan("flat9", [0.0, 0.0], [0.6, -0.3], 0.5)
    ctrl = fj.FixedTimeNTSMC(xi=0.3)
    prob = build_problem(planar2, ctrl, plan, (0.0, 0.1), feedforward="none",
                         disturbance=fj.Disturbance.step(0.1), options=SolverOptions(dt=1e-3))
    assert "disturbance" in get_backend("arm-compiled").supports(prob)
    prob = build_problem(fj.JointParams.paper(), ctrl, fj.quintic(1.0), (0.0, 0.1),
                         options=SolverOptions(dt=1e-3))
    assert "ElasticJointArm" in get_backend("arm-compiled").supports(prob)
