"""Arm planners of issue 12 (optimize/arm_planners.py), the comparison and ``flexjoint arm
compare``: each check compares against an independent reference (simulation, closed form,
finite differences, the shaper's transform) and can fail."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from flexjoint.analysis.arm_vibration import simulated_residual
from flexjoint.analysis.modes import held_motor_modes
from flexjoint.models.arm import ElasticJointArm
from flexjoint.models.links import Planar2Links
from flexjoint.optimize.arm_planners import (
    PLANNERS,
    TimeVaryingShapedPlan,
    minimum_duration,
    multimode_shaper,
    plan_flatness,
    plan_quintic,
    plan_time_varying_shaping,
    plan_zvd_multimode,
)
from flexjoint.optimize.arm_problem import ArmMove

ARM = ElasticJointArm.from_robot("planar2")
MOVE = ArmMove(ARM, np.zeros(2), np.radians([60.0, -30.0]), t_f=1.5, controller="fixed-time")


def test_registry_lists_every_planner_of_the_issue():
    for name in ("quintic", "hotp-pso", "zvd-multimode", "time-varying-shaping", "flatness",
                 "robust-minmax"):
        assert callable(PLANNERS[name])


@pytest.mark.slow
def test_flatness_leaves_no_residual_on_the_nominal_arm():
    plan = plan_flatness(MOVE)
    assert plan.success and plan.duration_s == MOVE.t_f
    r = simulated_residual(MOVE, plan, sample_time=0.0)    # the continuous-time identity
    assert r.residual_rad < 1e-6
    # the quintic of the same duration does leave one (the check can fail)
    assert simulated_residual(MOVE, plan_quintic(MOVE)).residual_rad > 1e-4


def test_flatness_with_joint_damping_says_it_fell_back():
    move = dataclasses.replace(MOVE, arm=ARM.replace(D=[0.5, 0.5]))
    plan = plan_flatness(move)
    assert not plan.success and "D = 0" in plan.message
    assert plan.motor_reference.mode == "static"


def test_multimode_shaper_cancels_every_goal_mode():
    shaper, per_mode = multimode_shaper(ARM, MOVE.goal, "zvd")
    m = held_motor_modes(ARM, MOVE.goal)
    w = 2 * np.pi * m.frequencies_hz
    assert len(per_mode) == 2 and len(shaper.times) == 9
    assert math.isclose(sum(shaper.amplitudes), 1.0, rel_tol=0, abs_tol=1e-14)
    assert np.all(np.abs(shaper.transform(w)) < 1e-12)
    # ZVD: zero slope too (robust), and not zero away from the modes
    h = 1e-4 * w
    slope = (np.abs(shaper.transform(w + h)) - np.abs(shaper.transform(w - h))) / (2 * h)
    assert np.all(np.abs(slope) < 1e-6)
    assert abs(shaper.transform(1.5 * w[0])) > 0.1
    # duration = one period of each mode
    assert math.isclose(shaper.duration, float(np.sum(1.0 / m.frequencies_hz)), rel_tol=1e-12)


@pytest.mark.parametrize("planner", [plan_zvd_multimode, plan_time_varying_shaping])
def test_shaped_plan_reaches_the_goal_at_rest(planner):
    plan = planner(MOVE)
    assert plan.success, plan.message
    assert math.isclose(plan.duration_s, MOVE.t_f, rel_tol=1e-12)   # fitted into t_f
    t = np.array([plan.duration_s, plan.duration_s + 0.3])
    q = plan.link_plan.evaluate(t, 2)
    assert np.allclose(q[0], MOVE.goal, atol=1e-13, rtol=0)
    assert np.allclose(q[1:], 0.0, atol=1e-12)
    th = plan.motor_reference.evaluate(t, 2)
    assert np.allclose(th[0], ARM.static_motor_angle(MOVE.goal), atol=1e-12, rtol=0)
    q0 = plan.link_plan.evaluate(np.array([0.0]), 1)
    assert np.allclose(q0[0], MOVE.start, atol=1e-14) and np.allclose(q0[1], 0.0, atol=1e-12)
    # by simulation: the links end at the goal (offset and amplitude small)
    r = simulated_residual(MOVE, plan)
    assert np.all(np.abs(r.offset_rad) < 1e-3)


def test_zvd_multimode_beats_the_quintic_by_simulation():
    rq = simulated_residual(MOVE, plan_quintic(MOVE)).residual_rad
    rz = simulated_residual(MOVE, plan_zvd_multimode(MOVE)).residual_rad
    assert rz < 0.5 * rq, (rz, rq)       # measured 1.24e-4 vs 4.50e-4 rad


def test_time_varying_plan_derivatives_match_finite_differences():
    plan = plan_time_varying_shaping(MOVE).link_plan
    assert isinstance(plan, TimeVaryingShapedPlan)
    t = np.linspace(0.05, plan.t_f - 0.05, 37)
    h = 1e-5
    r = plan.evaluate(t, 2)
    rp, rm = plan.evaluate(t + h, 0)[0], plan.evaluate(t - h, 0)[0]
    assert np.allclose(r[1], (rp - rm) / (2 * h), atol=1e-7, rtol=0)
    vp, vm = plan.evaluate(t + h, 1)[1], plan.evaluate(t - h, 1)[1]
    assert np.allclose(r[2], (vp - vm) / (2 * h), atol=1e-5, rtol=0)


def test_time_varying_shaping_equals_fixed_shaping_when_the_modes_do_not_change():
    # no gravity and only joint 1 moving: M depends on q2 alone, so the modes are constant
    arm = ElasticJointArm(Planar2Links(g0=0.0), K=[200.0, 100.0], B=[0.05, 0.02])
    move = ArmMove(arm, np.zeros(2), np.array([0.8, 0.0]), controller="fixed-time")
    a = plan_zvd_multimode(move).link_plan
    b = plan_time_varying_shaping(move).link_plan
    t = np.linspace(-0.1, move.t_f + 0.1, 301)
    assert np.allclose(a.evaluate(t, 2), b.evaluate(t, 2), atol=1e-11, rtol=0)


def test_minimum_duration_respects_the_torque_limit():
    lim = np.array([16.0, 3.0])
    res = minimum_duration("quintic", MOVE, torque_limit=lim, n_grid=10, rel_tol=0.02)
    assert res.success, res.message
    # re-simulate the returned duration independently of the search's bookkeeping
    mv = dataclasses.replace(MOVE, t_f=res.t_f_s)
    r = simulated_residual(mv, plan_quintic(mv))
    peak = np.asarray(r.info["peak_motor_torque_Nm"])
    assert np.all(peak <= lim * (1 + 1e-9)), peak
    assert r.residual_rad <= 1e-3
    # and it is (nearly) the shortest: 5 % shorter violates a constraint
    mv = dataclasses.replace(MOVE, t_f=0.95 * res.t_f_s)
    r = simulated_residual(mv, plan_quintic(mv))
    short_peak = np.asarray(r.info["peak_motor_torque_Nm"])
    assert np.any(short_peak > lim) or r.residual_rad > 1e-3


def test_minimum_duration_infeasible_says_which_constraint():
    res = minimum_duration("flatness", MOVE, torque_limit=[1.0, 1.0], n_grid=4)
    assert not res.success and math.isnan(res.duration_s)
    assert "peak torque" in res.message and "joint 1" in res.message


# ------------------------------------------------------------------------------------- CLI
@pytest.mark.slow
def test_cli_arm_compare_json_keys(run_cli, tmp_path):
    rc, out, err = run_cli("arm", "compare", "--robot", "planar2", "--goal", "60", "-30",
                        "--plan", "quintic", "flatness", "--no-open-loop", "--no-mujoco",
                        "--out", str(tmp_path / "cmp"), "--json")
    assert rc == 0, err
    data = json.loads(out)
    names = [p["name"] for p in data["planners"]]
    assert names == ["quintic", "flatness"]
    for p in data["planners"]:
        assert {"name", "duration_s", "residual_rad", "peak_motor_torque_Nm"} <= set(p)
        assert set(p["residual_rad"]) == {"nominal", "stiffness_x0.80", "stiffness_x1.20",
                                          "payload_x1.50"}
        assert len(p["peak_motor_torque_Nm"]) == 2
    flat = data["planners"][1]
    assert flat["residual_rad"]["nominal"] < 1e-6 < data["planners"][0]["residual_rad"][
        "nominal"]
    assert (tmp_path / "cmp" / "compare.json").is_file()
    assert (tmp_path / "cmp" / "sensitivity.png").stat().st_size > 10_000


@pytest.mark.parametrize("argv,needle", [
    (("--robot", "ur5", "--goal", "0", "0", "200", "0", "0", "0"), "joint 3"),
    (("--goal", "60", "-30", "--torque-limit", "1"), "torque-limit"),
    (("--goal", "60", "-30", "--stiffness-band", "0.01", "1.2"), "stiffness-band"),
    (("--goal", "60", "-30", "--stiffness-band", "1.1", "1.2"), "stiffness_band"),
    (("--goal", "60", "-30", "--plan", "nope"), "unknown planner"),
    (("--goal", "60",), "--goal has 1 values"),
])
def test_cli_arm_compare_bad_input_exits_2_with_one_line(run_cli, argv, needle):
    rc, out, err = run_cli("arm", "compare", *argv, "--json")
    assert rc == 2, (out, err)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0], err
    assert "Traceback" not in err


def test_cli_arm_compare_goal_limit_message_names_the_limit(run_cli):
    rc, _out, err = run_cli("arm", "compare", "--robot", "ur5", "--goal", "0", "0", "200",
                         "0", "0", "0")
    assert rc == 2
    assert "[-180, 180] deg" in err and "--goal[3] = 200 deg" in err and "joint 3" in err


@pytest.mark.slow
def test_ur5_compare_smoke():
    from flexjoint.experiments.arm_compare import compare_planners

    arm = ElasticJointArm.from_robot("ur5")
    move = ArmMove(arm, np.radians([0, -90, 90, -90, -90, 0]),
                   np.radians([10, -80, 80, -90, -90, 0]), t_f=1.5, settle=0.5,
                   controller="fixed-time")
    # the nominal residuals are the claim: no dense band check (when the band's ends meet the
    # target, 41 more closed-loop UR5 runs a planner; band_check itself is pinned on planar2
    # by test_compare_runs_the_dense_band_check_for_the_planners_that_meet_the_ends)
    res = compare_planners(move, planners=("quintic", "flatness"), open_loop=False,
                           sensitivity_scales=(), mujoco=False, band_points=0)
    assert res["band_check"] is None
    rows = {r["name"]: r for r in res["planners"]}
    assert rows["flatness"]["residual_rad"]["nominal"] < 1e-6
    assert rows["quintic"]["residual_rad"]["nominal"] > rows["flatness"]["residual_rad"][
        "nominal"]


@pytest.mark.slow
def test_report_section_vibration_free_arm_motion():
    from flexjoint.experiments.arm_compare import arm_vibration_summary
    from flexjoint.presentation.report import _arm_vibration_study

    data = arm_vibration_summary(quick=True)
    live = {r["name"]: r for r in data["live"]["planners"]}
    # the live run's fixed-time law is sampled at 2 kHz: the held torque leaves ~5e-5 rad
    # (continuous: < 1e-6, test_flatness_leaves_no_residual_on_the_nominal_arm)
    flat, quin = (live[k]["residual_rad"]["nominal"] for k in ("flatness", "quintic"))
    assert flat < 1e-4 and flat < quin / 5
    st = _arm_vibration_study(json.loads(json.dumps(data)))
    assert st["title"] == "Vibration-free arm motion"
    names = [row[0] for row in st["table"]["rows"]]
    assert "quintic" in names and "flatness" in names
    assert all(len(row) == len(st["table"]["head"]) for row in st["table"]["rows"])
    assert len(st["figures"]) >= 2 and all(len(f["b64"]) > 1000 for f in st["figures"])
    assert _arm_vibration_study({"error": "boom"})["paragraphs"] == ["Not available: boom"]


@pytest.mark.slow
def test_robust_minmax_says_so_when_a_band_check_diverges():
    """The fixed-time NTSMC diverges on planar2 when the arm is 20 % softer than its model;
    the robust planner's closed-loop verdict must then be success=False naming the scenario
    (it once reported 'converged ... worst simulated inf rad')."""
    from flexjoint.models.arm import ElasticJointArm
    from flexjoint.optimize.arm_problem import ArmMove
    from flexjoint.optimize.arm_pso import plan_robust_minmax

    arm = ElasticJointArm.from_robot("planar2")
    move = ArmMove(arm, [0.0, 0.0], np.radians([60.0, -30.0]), controller="fixed-time")
    plan = plan_robust_minmax(move, seed=0, n_particles=4, iterations=4, polish=False,
                              refine=False)
    assert not plan.success
    assert "diverged on stiffness x0.8" in plan.message
    assert not np.isfinite(plan.info["worst_simulated_residual_rad"])


def test_recorded_comparisons_are_strict_json():
    """The shipped comparison feeds the report, whose validator refuses non-finite numbers
    (an 'inf' once dropped the whole 'beyond the paper' section)."""
    from flexjoint.experiments.arm_compare import RECORDED_FILES, recorded_comparison

    for robot in RECORDED_FILES:
        data = recorded_comparison(robot)
        if data is not None:
            json.dumps(data, allow_nan=False)


# ------------------------------------------------ closed-loop refinement (pd-feedforward loop)
PD_MOVE = ArmMove(ARM, np.zeros(2), np.radians([30.0, -15.0]), t_f=1.2,
                  controller="pd-feedforward")


def _normalised_worst(move, plan, quintic_rad, factors=(100.0, 10.0)):
    """Worst over the verdict's scenarios of residual / (quintic residual / factor), every
    residual simulated afresh (1 ms samples, not the refinement's interpolated window)."""
    from flexjoint.analysis.arm_vibration import perturbed_arm
    from flexjoint.optimize.arm_pso import _corners

    out = []
    for label, ks, ps in _corners(move):
        a = perturbed_arm(move.arm, stiffness_scale=ks, payload_scale=ps)
        r = simulated_residual(move, plan, arm=a).residual_rad
        f = factors[0] if label == "nominal" else factors[1]
        out.append(r / (quintic_rad[label] / f))
    return max(out)


@pytest.mark.slow
def test_closed_loop_refinement_lowers_the_simulated_closed_loop_residual():
    """The PSO works on the modal estimate (ideal motor tracking); with the motor PD loop the
    link modes are ~5 % lower, which the refinement on the simulated closed loop corrects. The
    refined plan must beat the same swarm's unrefined plan on freshly simulated residuals of
    every band corner, normalised as documented (the check can fail: a refinement that does
    not help, or that reports a wrong normalisation, fails it)."""
    from flexjoint.analysis.arm_vibration import perturbed_arm
    from flexjoint.optimize.arm_pso import _corners, plan_robust_minmax

    kw = dict(seed=3, n_particles=6, iterations=4, polish=False, verify=False)
    raw = plan_robust_minmax(PD_MOVE, refine=False, **kw)
    ref = plan_robust_minmax(PD_MOVE, refine="closed-loop", refine_nfev=8, **kw)
    info = ref.info["refine"]
    assert info["mode"] == "closed-loop" and info["controller"] == "pd-feedforward"
    assert info["used"], info
    quintic = plan_quintic(PD_MOVE)
    q_rad = {label: simulated_residual(PD_MOVE, quintic, arm=perturbed_arm(
        ARM, stiffness_scale=ks, payload_scale=ps)).residual_rad
        for label, ks, ps in _corners(PD_MOVE)}
    notch = info.get("quintic_notch")     # the fifth scenario: the quintic's notch
    if notch is not None:
        ks = notch["scale"]
        q_rad[f"stiffness x{ks:.4g}"] = simulated_residual(
            PD_MOVE, quintic, arm=perturbed_arm(ARM, stiffness_scale=ks)).residual_rad
    assert set(info["normalised_by_rad"]) == set(q_rad)
    # the normalisation recorded is the quintic's simulated residual over the factor
    for label, scale in info["normalised_by_rad"].items():
        f = 100.0 if label == "nominal" else 10.0
        assert scale == pytest.approx(q_rad[label] / f, rel=1e-9)
    w_raw = _normalised_worst(PD_MOVE, raw, q_rad)
    w_ref = _normalised_worst(PD_MOVE, ref, q_rad)
    assert w_ref < 0.5 * w_raw, (w_raw, w_ref)
    # the refinement's own worst (interpolated window) agrees with the fresh one to 5 %
    assert info["worst_normalised_after"] == pytest.approx(w_ref, rel=0.05)


def test_refine_auto_picks_the_loop_and_bad_refine_options_are_named():
    from flexjoint.errors import InvalidParameterError
    from flexjoint.optimize.arm_pso import _refine_mode, plan_hotp_pso, plan_robust_minmax

    assert _refine_mode(PD_MOVE, "auto", None) == "closed-loop"
    assert _refine_mode(MOVE, "auto", None) == "ideal-motor"          # fixed-time NTSMC
    assert _refine_mode(PD_MOVE, "auto", "fixed-time") == "ideal-motor"
    assert _refine_mode(PD_MOVE, False, None) == "none"
    with pytest.raises(InvalidParameterError, match="refine must be.*closed-loop"):
        plan_robust_minmax(PD_MOVE, refine="sometimes")
    with pytest.raises(InvalidParameterError, match="refine_factors must be two positive"):
        plan_hotp_pso(PD_MOVE, refine_factors=(100.0, 0.0))
    with pytest.raises(InvalidParameterError, match="refine_nfev"):
        plan_hotp_pso(PD_MOVE, refine_nfev=0)


def test_target_verdict_needs_every_case_and_a_successful_plan():
    from flexjoint.experiments.arm_compare import target_verdict

    def row(name, nom, lo, hi, ok=True):
        return {"name": name, "success": ok, "residual_rad": {
            "nominal": nom, "stiffness_x0.80": lo, "stiffness_x1.20": hi,
            "payload_x1.50": 1.0}}

    res = {"planners": [row("quintic", 1e-2, 2e-2, 4e-3),
                        row("a", 9e-5, 1.9e-3, 3.9e-4),      # 111x, 10.5x, 10.3x: met
                        row("b", 1e-6, None, 1e-6),           # diverged at -20 %: not met
                        row("c", 1e-6, 1e-6, 1e-6, ok=False),  # failed plan: not met
                        row("d", 1.1e-4, 1e-6, 1e-6)]}        # 91x at nominal: not met
    v = target_verdict(res)
    assert v["met_by"] == ["a"]
    assert v["factors"]["a"]["nominal"] == pytest.approx(1e-2 / 9e-5)
    assert v["factors"]["b"]["stiffness_x0.80"] is None
    assert target_verdict(res, nominal=90.0)["met_by"] == ["a", "d"]


@pytest.mark.slow
def test_open_loop_for_some_planners_only_says_not_run_for_the_others():
    from flexjoint.errors import InvalidParameterError
    from flexjoint.experiments.arm_compare import compare_planners, comparison_rows

    move = ArmMove(ARM, np.zeros(2), np.radians([20.0, -10.0]), t_f=1.5,
                   controller="pd-feedforward")
    res = compare_planners(move, planners=("quintic", "flatness"), open_loop=("flatness",),
                           sensitivity_scales=(), mujoco=False)
    rows = {r["name"]: r for r in res["planners"]}
    assert rows["quintic"]["open_loop_residual_rad"] is None
    flat = rows["flatness"]["open_loop_residual_rad"]["nominal"]
    # independent: the open-loop replay of the exact plan on the nominal arm stays on it
    assert flat == pytest.approx(simulated_residual(move, plan_flatness(move),
                                                    controller="open-loop").residual_rad)
    table = {r[0]: r for r in comparison_rows(res, open_loop=True)}
    assert table["quintic"][2:6] == ["not run"] * 4 and table["flatness"][2] != "not run"
    with pytest.raises(InvalidParameterError, match="open_loop names planners"):
        compare_planners(move, planners=("quintic",), open_loop=("flatness",))


def test_case_keys_are_named_from_the_actual_scales(run_cli):
    from flexjoint.experiments.arm_compare import case_keys, case_label, comparison_rows

    assert case_keys((0.9, 1.1), 2.0) == ("nominal", "stiffness_x0.90", "stiffness_x1.10",
                                          "payload_x2.00")
    assert case_keys((0.8125, 1.2), 1.5)[1] == "stiffness_x0.8125"   # no rounding to x0.81
    assert case_label("stiffness_x0.90") == "K ×0.90"
    rc, out, err = run_cli("arm", "compare", "--robot", "planar2", "--goal", "20", "-10",
                           "--controller", "pd-feedforward", "--plan", "quintic",
                           "flatness", "--no-open-loop", "--no-mujoco", "--sensitivity", "1.0",
                           "--stiffness-band", "0.9", "1.1", "--payload-scale", "2", "--json")
    assert rc == 0, err
    data = json.loads(out)
    for p in data["planners"]:
        assert set(p["residual_rad"]) == {"nominal", "stiffness_x0.90", "stiffness_x1.10",
                                          "payload_x2.00"}
    # the text table's header names the same cases, no stale "minus20"/"plus50"
    rc, out, err = run_cli("arm", "compare", "--robot", "planar2", "--goal", "20", "-10",
                           "--controller", "pd-feedforward", "--plan", "quintic",
                           "--no-open-loop", "--no-mujoco", "--sensitivity", "1.0",
                           "--stiffness-band", "0.9", "1.1", "--payload-scale", "2")
    assert rc == 0, err
    assert "K ×0.90" in out and "payload ×2.00" in out and "minus20" not in out
    assert len(comparison_rows(data)[0]) == 7


def test_recorded_results_are_rekeyed_by_their_scales():
    from flexjoint.experiments.arm_compare import recorded_comparison, result_cases

    rec = recorded_comparison("planar2")
    assert rec is not None
    keys = result_cases(rec)
    assert keys == ("nominal", "stiffness_x0.80", "stiffness_x1.20", "payload_x1.50")
    for row in rec["planners"]:
        assert set(row["residual_rad"]) == set(keys)


def test_band_claim_rests_on_a_dense_grid():
    """target_verdict's band_grid: a planner that meets the target at both band ends but
    falls below it between them (a notch) is not met across the band."""
    from flexjoint.experiments.arm_compare import target_verdict

    def row(name, nom, lo, hi):
        return {"name": name, "success": True, "residual_rad": {
            "nominal": nom, "stiffness_x0.80": lo, "stiffness_x1.20": hi,
            "payload_x1.50": 1.0}}

    s = np.linspace(0.8, 1.2, 41)
    quintic = 1e-2 * np.ones(41)
    notch = 1e-4 * np.ones(41)
    notch[30] = 2e-3                   # 5x at K x1.1: the ends are fine, the interior is not
    res = {"planners": [row("quintic", 1e-2, 1e-2, 1e-2), row("a", 1e-5, 1e-4, 1e-4),
                        row("b", 1e-5, 1e-4, 1e-4)],
           "band_check": {"stiffness_scale": s.tolist(),
                          "residual_rad": {"quintic": quintic.tolist(), "a": notch.tolist(),
                                           "b": (1e-4 * np.ones(41)).tolist()}}}
    v = target_verdict(res)
    assert v["met_by"] == ["a", "b"]
    assert v["band_grid"]["points"] == 41 and v["band_grid"]["met_by"] == ["b"]
    f, at = v["band_grid"]["min_factor"]["a"]
    assert f == pytest.approx(5.0) and at == pytest.approx(1.1)


def test_compare_runs_the_dense_band_check_for_the_planners_that_meet_the_ends():
    from flexjoint.experiments.arm_compare import compare_planners, target_verdict

    move = ArmMove(ARM, np.zeros(2), np.radians([20.0, -10.0]), t_f=1.5,
                   controller="pd-feedforward")
    res = compare_planners(move, planners=("quintic", "flatness"), open_loop=False,
                           sensitivity_scales=(), mujoco=False, band_points=5)
    v = target_verdict(res)
    bc = res["band_check"]
    if v["met_by"]:
        assert bc["stiffness_scale"] == pytest.approx(np.linspace(0.8, 1.2, 5))
        assert set(bc["residual_rad"]) == {"quintic", *v["met_by"]}
        # the grid's ends are the table's band cases (the same simulation)
        rows = {r["name"]: r["residual_rad"] for r in res["planners"]}
        assert bc["residual_rad"]["quintic"][0] == pytest.approx(
            rows["quintic"]["stiffness_x0.80"], rel=1e-9)
    else:
        assert bc is None


def test_pso_planner_swarm_batch_equals_the_particle_by_particle_cost():
    """The swarm evaluated as one batch (modal_bounds) gives the same costs and the same
    polish vectors as the planner's per-plan cost and vector (same seed)."""
    from flexjoint.analysis.arm_vibration import modal_residual, perturbed_arm
    from flexjoint.optimize.arm_pso import (
        _batch_costs,
        _contributions,
        _static_plan,
        robust_family_coefficients,
    )
    from flexjoint.trajectories.polynomial import PolynomialTrajectory

    arm = ElasticJointArm.from_robot("planar2")
    move = ArmMove(arm, np.zeros(2), np.radians([30.0, -15.0]))
    arms = [arm, perturbed_arm(arm, stiffness_scale=1.2)]
    rng = np.random.default_rng(0)
    X = np.concatenate([rng.uniform(-10.0, 10.0, (4, 2)), rng.uniform(1.0, 1.5, (4, 2))],
                       axis=1)

    def plan(x):
        return _static_plan(move, [PolynomialTrajectory(
            robust_family_coefficients([x[j]]), float(x[2 + j]), 0.0, float(move.goal[j]))
            for j in range(2)], "test", {})

    plans = [plan(x) for x in X]
    costs, vecs = _batch_costs(move, arms, plans, "adiabatic", "pd-feedforward")
    for p, c, v in zip(plans, costs, vecs, strict=True):
        ref = max(modal_residual(a, p, model=arm, method="bound", settle=move.settle,
                                 loop="pd-feedforward").residual_rad for a in arms)
        assert c == pytest.approx(ref, rel=1e-12)
        vref = np.concatenate([_contributions(a, p, arm, "adiabatic", move.settle,
                                              "pd-feedforward") for a in arms])
        np.testing.assert_allclose(v, vref, rtol=1e-9, atol=1e-13 * np.abs(vref).max())


def test_quick_options_are_accepted_by_the_planners():
    """`arm compare --quick`'s settings name real planner keywords and shrink every budget."""
    import inspect

    from flexjoint.experiments.arm_compare import BAND_GRID_POINTS, QUICK
    from flexjoint.optimize.arm_pso import plan_hotp_pso, plan_robust_minmax

    funcs = {"hotp-pso": plan_hotp_pso, "robust-minmax": plan_robust_minmax}
    for name, opts in QUICK["planner_options"].items():
        params = inspect.signature(funcs[name]).parameters
        for key, val in opts.items():
            assert key in params, (name, key)
            default = params[key].default
            if default is not None:
                assert val < default, (name, key)
    assert 2 <= QUICK["band_points"] < BAND_GRID_POINTS
