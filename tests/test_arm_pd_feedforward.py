"""The stiffness-robust arm loop (issue 12): collocated motor PD + nominal feed-forward
(``MotorPDFeedforward``, controller ``"pd-feedforward"``), and the compiled kernels' input-shaped
plans it made affordable."""

from __future__ import annotations

import json

import numpy as np
import pytest

from flexjoint.analysis.arm_vibration import perturbed_arm, simulated_residual
from flexjoint.control.pd_feedforward import MotorPDFeedforward
from flexjoint.errors import InvalidParameterError
from flexjoint.models.arm import ElasticJointArm
from flexjoint.optimize.arm_planners import get_planner
from flexjoint.optimize.arm_problem import ArmMove


@pytest.fixture(scope="module")
def planar2():
    return ElasticJointArm.from_robot("planar2")


@pytest.fixture(scope="module")
def move(planar2):
    return ArmMove(planar2, np.zeros(2), np.radians([60.0, -30.0]), t_f=1.5,
                   controller="pd-feedforward")


def test_at_rest_on_the_goal_gives_the_gravity_torque(planar2, move):
    """Static reference, past the plan, zero errors: τ = K̂(θ_d − q_d) = g(goal) exactly."""
    plan = get_planner("quintic")(move)
    c = MotorPDFeedforward.for_arm(planar2, plan.motor_reference)
    z = np.zeros(2)
    u, _zd, _sig = c.law(2.0, z, z, z, np.zeros((2, 0)))
    tau = -planar2.B * u
    assert np.allclose(tau, planar2.gravity(move.goal), rtol=1e-12, atol=1e-12)
    # and at the start (t = 0), the start pose's gravity torque
    u0, _zd, _sig = c.law(0.0, z, z, z, np.zeros((2, 0)))
    assert np.allclose(-planar2.B * u0, planar2.gravity(move.start), rtol=1e-12, atol=1e-12)


def test_feedback_part_is_the_motor_pd(planar2, move):
    plan = get_planner("flatness")(move)
    c = MotorPDFeedforward.for_arm(planar2, plan.motor_reference, stiffness_ratio=4.0,
                                   zeta=0.5)
    assert np.allclose(c.kp, 4.0 * planar2.K)
    assert np.allclose(c.kd, 2 * 0.5 * np.sqrt(5.0 * planar2.K * planar2.B))
    rng = np.random.default_rng(3)
    for t in rng.uniform(0.0, 2.0, 5):
        e1, e2 = rng.normal(size=2), rng.normal(size=2)
        u, _zd, _s = c.law(t, e1, e2, rng.normal(size=2), np.zeros((2, 0)))
        ff = plan.motor_reference.torque(np.asarray(t))
        assert np.allclose(-planar2.B * u - ff, c.kp * e1 + c.kd * e2, rtol=1e-12, atol=1e-12)
    # vectorised over time (the driver's lazy signals)
    t = np.linspace(0.0, 2.0, 7)
    e = np.zeros((7, 2))
    u, _zd, _s = c.law(t, e, e, e, np.zeros((7, 2, 0)))
    assert np.allclose(-planar2.B * u, plan.motor_reference.torque(t), rtol=1e-12)


@pytest.mark.parametrize("kw, word", [({"kp": 0.0}, "kp"), ({"kd": [1.0, -2.0]}, "kd"),
                                      ({"motor_inertia": np.nan}, "motor_inertia"),
                                      ({"reference": object()}, "torque(t)")])
def test_bad_gains_are_named(kw, word):
    with pytest.raises(InvalidParameterError, match=word.replace("(", r"\(").replace(")", r"\)")):
        MotorPDFeedforward(**kw)


def test_for_arm_rejects_bad_ratio(planar2):
    with pytest.raises(InvalidParameterError, match="stiffness_ratio"):
        MotorPDFeedforward.for_arm(planar2, stiffness_ratio=-1.0)


@pytest.mark.slow
def test_closed_loop_survives_the_soft_end_of_the_band(planar2, move):
    """K −20 %: the fixed-time NTSMC (paper gains) diverges, the motor PD + ff converges."""
    plan = get_planner("flatness")(move)
    soft = perturbed_arm(planar2, stiffness_scale=0.8)
    r = simulated_residual(move, plan, arm=soft, sample_time=0.0)    # continuous
    assert r.info["controller"] == "pd-feedforward"
    assert np.isfinite(r.residual_rad) and r.residual_rad < 2e-3     # measured 9.2e-4 rad
    # ... and its motors are back on the reference at the end
    assert max(r.info["max_abs_deviation_rad"]) < 0.05
    nominal = simulated_residual(move, plan, sample_time=0.0)
    assert nominal.residual_rad < 1e-9      # exact feed-forward on the nominal arm, continuous
    # sampled at 2 kHz (the default) the held feed-forward torque leaves a little
    assert simulated_residual(move, plan).residual_rad < 1e-6
    from flexjoint.errors import SimulationDivergedError

    try:
        ft = simulated_residual(move, plan, controller="fixed-time", arm=soft,
                                sample_time=0.0)
    except SimulationDivergedError:
        pass
    else:
        assert not ft.residual_rad < 0.05   # diverged or at least swamped


@pytest.mark.slow
def test_compiled_matches_numpy_rk4_on_a_shaped_plan(planar2):
    """An input-shaped plan now runs on the compiled backend: same motion as numpy RK4."""
    mv = ArmMove(planar2, np.zeros(2), np.radians([20.0, -10.0]), t_f=0.6, settle=0.2,
                 controller="pd-feedforward")
    plan = get_planner("zvd-multimode")(mv)
    arm = perturbed_arm(planar2, stiffness_scale=0.8)
    a = simulated_residual(mv, plan, arm=arm, keep_series=True, sample_time=0.0)
    b = simulated_residual(mv, plan, arm=arm, keep_series=True, solver="rk4",
                          sample_time=0.0)
    assert a.info["backend"] == "arm-compiled" and b.info["backend"] == "rk4"
    assert np.abs(np.asarray(a.info["q"]) - np.asarray(b.info["q"])).max() < 1e-7
    assert a.residual_rad == pytest.approx(b.residual_rad, rel=1e-5)


@pytest.mark.slow
def test_kernel_plan_of_a_shaped_trajectory_matches_python(planar2):
    from flexjoint._compiled.arm import _plan, pack_plan
    from flexjoint.trajectories.joint_space import JointSpacePlan
    from flexjoint.trajectories.polynomial import HOTP
    from flexjoint.trajectories.shaping import ShapedTrajectory, ei_shaper, zvd_shaper

    plan = JointSpacePlan([ShapedTrajectory(HOTP(0.1, 0.8, 0.2, -0.4), zvd_shaper(20.0, 0.05)),
                           ShapedTrajectory(HOTP(0.0, 0.5, -0.3, 0.7), ei_shaper(35.0, 0.0))])
    refc, refs = pack_plan(plan)
    out = np.zeros(5)
    for t in np.linspace(-0.1, 1.2, 57):
        for j, tr in enumerate(plan.trajectories):
            _plan(float(t), refc, refs, j, out)
            want = np.asarray(tr.evaluate(np.asarray(t), 4))
            assert np.allclose(out, want, rtol=1e-11, atol=1e-9), (t, j)


@pytest.mark.slow
def test_cli_compare_pd_feedforward(run_cli):
    rc, out, err = run_cli("arm", "compare", "--robot", "planar2", "--goal", "60", "-30",
                        "--controller", "pd-feedforward", "--plan", "quintic", "flatness",
                        "--no-open-loop", "--no-mujoco", "--sensitivity", "1.0", "--json")
    assert rc == 0, err
    data = json.loads(out)
    assert data["controller"] == "pd-feedforward"
    rows = {r["name"]: r["residual_rad"] for r in data["planners"]}
    for case in ("nominal", "stiffness_x0.80", "stiffness_x1.20", "payload_x1.50"):
        assert rows["flatness"][case] is not None and rows["quintic"][case] is not None
    assert rows["flatness"]["stiffness_x0.80"] < rows["quintic"]["stiffness_x0.80"] / 5


def test_cli_compare_bad_controller_exit_2(run_cli):
    rc, out, err = run_cli("arm", "compare", "--robot", "planar2", "--goal", "60", "-30",
                        "--controller", "pd-feedfwd")
    assert rc == 2
    lines = [ln for ln in err.strip().splitlines() if ln]
    assert len(lines) == 1 and "pd-feedforward" in lines[0] and "Traceback" not in err


def test_closed_loop_modes_of_the_motor_pd(planar2):
    """At rest on a pose the loop is linear: stable, link modes just below the held-motor
    ones (the PD spring K_p = 10 K̂ in series with K: ω² × 10/11, −4.7 %)."""
    from flexjoint.analysis.arm_vibration import closed_loop_modes
    from flexjoint.analysis.modes import held_motor_modes

    q = np.radians([60.0, -30.0])
    m = closed_loop_modes(planar2, q, "pd-feedforward")
    assert m.linearizable and m.stable
    held = np.sqrt(held_motor_modes(planar2, q).omega_squared) / (2 * np.pi)
    low = np.sort(m.frequencies_hz)[:2]
    assert np.all(low < held) and np.all(low > 0.93 * held), (low, held)


@pytest.mark.slow
def test_report_shows_each_recorded_comparison_with_its_loop():
    from flexjoint.experiments.arm_compare import RECORDED_FILES, recorded_comparison
    from flexjoint.presentation.report import _arm_recorded_studies

    recorded = {k: recorded_comparison(k) for k in RECORDED_FILES}
    assert recorded["ur5"] is not None and recorded["planar2-pd-feedforward"] is not None
    studies = _arm_recorded_studies({"live": None, "recorded": recorded})
    assert len(studies) == 2
    for st in studies:
        assert "pd-feedforward" in st["title"] and "collocated motor PD" in st["paragraphs"][0]
        assert all(len(row) == len(st["table"]["head"]) for row in st["table"]["rows"])
        assert {row[0].split(" ")[0] for row in st["table"]["rows"]} >= {"quintic", "flatness"}
        assert st["figures"] and len(st["figures"][0]["b64"]) > 1000


def test_compare_planners_rejects_an_unknown_controller(move):
    from flexjoint.experiments.arm_compare import compare_planners

    with pytest.raises(InvalidParameterError, match="pd-feedforward"):
        compare_planners(move, planners=("quintic",), controller="pd-feedforwad")
