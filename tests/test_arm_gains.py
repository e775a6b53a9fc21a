"""Loop gains designed from the arm (issue 26, item 2): the stiffness interval of each loop."""

from __future__ import annotations

import json

import numpy as np
import pytest

from flexjoint.cli import main
from flexjoint.errors import InvalidParameterError
from flexjoint.models.arm import ElasticJointArm, perturbed_arm
from flexjoint.optimize.arm_gains import design_gains
from flexjoint.optimize.arm_problem import ArmMove

ARM = ElasticJointArm.from_robot("planar2")


def _run(capsys, *argv):
    try:
        rc = main(list(argv))
    except SystemExit as exc:
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, err


def _static_pd(arm, q, kp, s):
    """Independent: the loop's static stiffness [[K_s + G, -K_s], [-K_s, K_s + K_p]] is
    positive definite (with motor damping, the necessary condition of stability)."""
    true = perturbed_arm(arm, stiffness_scale=s)
    n = arm.n_joints
    K = np.diag(true.K)
    G = true.links.gravity_jacobian(q)
    S = np.block([[K + 0.5 * (G + G.T), -K], [-K, K + np.diag(kp)]])
    return bool(np.linalg.eigvalsh(S)[0] > 0.0) and S.shape == (2 * n, 2 * n)


def test_pd_feedforward_interval_ends_where_the_static_stiffness_is_lost():
    # at q1 = 90 deg gravity pulls hardest against the joint springs: a soft enough arm
    # cannot hold the links up, whatever the loop does
    q = np.radians([90.0, 0.0])
    move = ArmMove(ARM, q, q + np.radians([1.0, 1.0]), t_f=1.5)
    d = design_gains(move, "pd-feedforward", band=(0.8, 1.2), search_range=(0.01, 3.0),
                     poses=2)
    kp = np.asarray(d.gains["kp_Nm_per_rad"])
    grid = np.geomspace(0.01, 3.0, 121)
    want = min(s for s in grid if all(_static_pd(ARM, qq, kp, s) for qq in
                                      (move.start, move.goal)))
    lo, hi = d.stable_interval
    assert 0.01 < lo and abs(lo / want - 1.0) <= 1.5 * d.resolution, (lo, want)
    assert hi == pytest.approx(3.0)          # the search limit: "at least"
    assert d.band_inside and d.success
    assert all(c["stable"] for c in d.confirmed.values())


def test_design_input_errors():
    move = ArmMove(ARM, np.zeros(2), np.radians([20.0, -10.0]), t_f=1.5)
    with pytest.raises(InvalidParameterError, match="controller must be one of"):
        design_gains(move, "lqr")
    with pytest.raises(InvalidParameterError, match="low <= 1 <= high"):
        design_gains(move, band=(1.1, 1.3))
    with pytest.raises(InvalidParameterError, match="must reach beyond the band"):
        design_gains(move, band=(0.5, 1.2), search_range=(0.6, 3.0))


@pytest.mark.slow
def test_fixed_time_design_covers_0p7_1p3_on_planar2():
    """The paper's T_s = 1 runs away just below the model stiffness; the design picks a
    faster T_s whose simulated loop is stable over K x [0.7, 1.3] (issue 26's target)."""
    move = ArmMove(ARM, np.zeros(2), np.radians([60.0, -30.0]), t_f=1.5)
    d = design_gains(move, "fixed-time", band=(0.7, 1.3))
    first = d.candidates[0]
    assert first["T_s"] == 1.0 and 0.95 < first["stable_interval"][0] < 1.0
    assert d.success and d.gains["T_s"] < 1.0
    assert d.stable_interval[0] <= 0.7 and d.stable_interval[1] >= 1.3


def test_cli_arm_gains_json(capsys):
    rc, out, err = _run(capsys, "arm", "gains", "--goal", "20", "-10", "--controller",
                        "pd-feedforward", "--json")
    assert rc == 0, err
    data = json.loads(out)
    (d,) = data["designs"]
    assert d["controller"] == "pd-feedforward" and d["success"] is True
    assert d["stable_interval"][0] <= 0.8 and d["stable_interval"][1] >= 1.2
    assert data["band"] == [0.8, 1.2] and data["assumptions"] == []
    rc, out, err = _run(capsys, "arm", "gains", "--stiffness-band", "1.1", "1.3")
    assert rc == 2 and "--stiffness-band must be LOW <= 1 <= HIGH" in err
    assert len(err.strip().splitlines()) == 1
