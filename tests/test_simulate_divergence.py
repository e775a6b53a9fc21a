"""Runaway is a status, never a number; an integrator fallback is never silent (issue 22).

The driver checks every run, whatever the backend, against the physical envelope
(:data:`flexjoint.simulation.driver.ENVELOPE_RAD`): a link error |q − q_d| or a deflection
|q − θ| that grows by more than π rad beyond its value at t0 makes the run
``Status.DIVERGED`` (success False, a message naming the joint, the time and the bound).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest

from flexjoint import (
    HOTP,
    DoubtfulSettingWarning,
    FixedTimeNTSMC,
    JointParams,
    SimulationDivergedError,
    simulate,
)
from flexjoint.control import Controller
from flexjoint.simulation.driver import ENVELOPE_RAD
from flexjoint.simulation.result import Status

P = JointParams.paper()
D2R = math.pi / 180
REF = HOTP(4.2146e-3, 2.928, 15 * D2R, 45 * D2R)


@dataclass(frozen=True)
class _PD(Controller):
    """Feedback-linearising PD; kp < 0 makes the motor error grow like e^{2.07 t}."""

    kp: float = 25.0
    kd: float = 10.0
    sample_time: float = 0.0        # the continuous loop (numpy "rk4")
    name: ClassVar[str] = "pd-envelope-test"

    def _law(self, t, e1, e2, phi, z):
        return (-phi - self.kp * e1 - self.kd * e2, np.zeros((*np.shape(e1), 0)),
                {"s": e2 + e1})


@pytest.mark.slow
@pytest.mark.parametrize("solver", ["rk4", "scipy"])
def test_single_joint_runaway_is_diverged_with_joint_and_time(solver):
    unstable = _PD(kp=-25.0)
    span = (0.0, 3.0)
    # (scipy cannot flag: its record is the rk4 one, the raise below is its own)
    res = simulate(P, unstable, REF, span, solver="rk4", dt=1e-3, on_failure="flag")
    assert res.status == Status.DIVERGED and not res.success
    assert res.diverged and res.failed
    assert "the loop diverged" in res.message and "π rad" in res.message
    # the time named is where the record (up to the runaway) leaves the envelope
    t_named = float(res.message.split("at t=")[1].split(" s")[0])
    ok = np.isfinite(res.x[:, 0])
    k_nan = int(np.flatnonzero(~ok)[0])
    assert res.t[k_nan] == pytest.approx(t_named, abs=1e-12)
    qd = REF.evaluate(res.t, 0)[0]
    assert np.all(np.abs(res.x[:k_nan, 0] - qd[:k_nan])
                  <= ENVELOPE_RAD + abs(res.x[0, 0] - qd[0]))
    # the growth rate of the unstable PD: e ~ e^{2.07 t} from 15°, so the exit is near
    # t = ln((π + 0.26) / 0.26) / 2.07 ≈ 1.2 s (the link follows the motor closely)
    assert 0.8 < t_named < 1.6
    assert np.all(np.abs(res.x[:k_nan]) < 1e3)
    with pytest.raises(SimulationDivergedError, match=r"the loop diverged: the joint's link "
                       r"error .* exceeds the link envelope π rad .* at t=") as ei:
        simulate(P, unstable, REF, span, solver=solver, dt=1e-3)
    assert ei.value.time == pytest.approx(t_named, abs=2e-3)      # one output step


def test_a_stable_loop_is_not_flagged():
    res = simulate(P, _PD(), REF, (0.0, 3.0), solver="rk4", dt=1e-3)
    assert res.success and res.status == Status.SUCCESS and res.fallback is None
    assert res.metadata["envelope_rad"] == ENVELOPE_RAD


@pytest.mark.slow
def test_batch_flags_per_run():
    res = simulate(P, [_PD(kp=-25.0), _PD()], REF, (0.0, 3.0), solver="rk4", dt=1e-3,
                   on_failure="flag")
    assert res.status.tolist() == [int(Status.DIVERGED), int(Status.SUCCESS)]
    assert res.diverged.tolist() == [True, False]
    assert "run 0: the loop diverged" in res.message
    assert np.all(np.isfinite(res.x[:, 1])) and np.isnan(res.x[-1, 0]).all()
    alone = simulate(P, _PD(), REF, (0.0, 3.0), solver="rk4", dt=1e-3)
    np.testing.assert_allclose(res.x[:, 1], alone.x, rtol=0, atol=1e-12)


def test_fallback_is_in_status_message_and_metadata():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        ctrl = FixedTimeNTSMC(sample_time=0.0)   # continuous: "auto" picks the adaptive one
    # a step budget too small for the adaptive backend: "auto" re-runs with the fixed step
    res = simulate(P, ctrl, REF, (0.0, 1.0), options={"max_steps": 20})
    assert res.success and res.status == Status.SUCCESS
    assert res.fallback is not None and "re-run with rk4-compiled" in res.fallback
    assert "fallback:" in res.message and res.metadata["fallback"] == res.fallback
    assert res.metadata["integrator"] == "rk4-compiled"
    assert res.to_dict(arrays=False)["fallback"] == res.fallback
    ok = simulate(P, ctrl, REF, (0.0, 1.0))
    assert ok.fallback is None and "fallback" not in ok.message


@pytest.mark.slow
def test_planar2_stiffness_minus_10_percent_fixed_time_is_diverged():
    """Issue 22's case: planar2 with K × 0.9, the fixed-time loop on the nominal model. It
    used to report success with an 89 rad 'residual' after a silent fallback."""
    from flexjoint.analysis.arm_tracking import track_arm
    from flexjoint.models.arm import ElasticJointArm

    arm = ElasticJointArm.from_robot("planar2")
    soft = arm.replace(K=arm.K * 0.9)
    res, m = track_arm(soft, np.radians([60.0, -30.0]), model=arm, controller="fixed-time")
    assert not res.success and res.status == Status.DIVERGED
    assert m["success"] is False and m["status"] == "diverged" and m["diverged"]
    assert m["residual_vibration_rad"] is None
    assert "joint 1's link error" in m["message"] and "at t=" in m["message"]
    t_named = float(m["message"].split("at t=")[1].split(" s")[0])
    # independent record: the link 1 error up to the named time is inside the envelope,
    # and the first NaN of the flagged record is at the named time
    from flexjoint.trajectories.joint_space import joint_plan

    q = res.x[:, :2]
    plan = joint_plan("flat9", np.zeros(2), np.radians([60.0, -30.0]), 1.5)
    qd = plan.evaluate(res.t, 0)[0]
    k = int(np.flatnonzero(~np.isfinite(q[:, 0]))[0])
    assert res.t[k] == pytest.approx(t_named, abs=1e-12)
    e = np.abs(q[:k] - qd[:k])
    assert np.all(e <= ENVELOPE_RAD + e[0])
    assert e[-1, 0] > 0.9 * ENVELOPE_RAD             # it was leaving: not a spurious flag


def test_flagged_auto_falls_back_like_the_raising_one():
    """on_failure='flag' and 'raise' take the same route: a collapsed adaptive step of
    solver='auto' is re-run with the fixed step and named, in both."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        ctrl = FixedTimeNTSMC(sample_time=0.0)
    a = simulate(P, ctrl, REF, (0.0, 1.0), options={"max_steps": 20}, on_failure="flag")
    b = simulate(P, ctrl, REF, (0.0, 1.0), options={"max_steps": 20})
    assert a.success and b.success and a.fallback == b.fallback is not None
    np.testing.assert_array_equal(a.x, b.x)
