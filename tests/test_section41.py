"""Section 4.1 data (Cases 1-3, Table 2, PSO optimum, Fig. 8 series)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from flexjoint import JointParams, hotp_residual
from flexjoint._io import json_default
from flexjoint.experiments.section41 import (
    PAPER_OPTIMUM,
    TABLE2_POINTS,
    case1_trajectories,
    case2_trajectories,
    case3_trajectories,
    residual_time_series,
    run_section41,
    table2,
)

P = JointParams.paper()


@pytest.fixture(scope="module")
def results():
    return run_section41(iterations=60, n_points=101, series_points=201)


def test_cases_boundary_values_and_parameters():
    c1 = case1_trajectories(n_points=51)
    assert [c.t_f for c in c1] == [3.0, 3.5, 4.0, 4.5, 5.0]
    for c in c1:
        assert c.position[0] == pytest.approx(math.radians(10), abs=1e-15)
        assert c.position[-1] == pytest.approx(math.radians(45), abs=1e-14)
        np.testing.assert_allclose(c.velocity[[0, -1]], 0.0, rtol=0, atol=1e-14)
        np.testing.assert_allclose(c.acceleration[[0, -1]], 0.0, rtol=0, atol=1e-13)
        assert c.t[-1] == c.t_f and c.eps6 == 1.0
    c2 = case2_trajectories(n_points=51)
    np.testing.assert_allclose([c.position[0] for c in c2],
                               np.radians([0, 2.5, 5, 7.5, 10]), rtol=0, atol=1e-15)
    hotp, cubic = case3_trajectories(n_points=51)
    assert hotp.kind == "hotp" and cubic.kind == "cubic"
    # Fig. 7: HOTP acceleration starts at 0, the cubic's does not (jump from rest)
    assert hotp.acceleration[0] == pytest.approx(0.0, abs=1e-14)
    assert cubic.acceleration[0] == pytest.approx(6 * math.radians(10) / 9.0, rel=1e-12)


def test_table2_rows_agree_between_closed_form_and_simulations():
    rows = table2(P)
    assert [(r.t_f, r.eps6) for r in rows] == list(TABLE2_POINTS)
    for r in rows:
        assert abs(r.closed_form - r.simulated) <= 1e-9
        assert abs(r.closed_form - r.simulated_gravity) <= 1e-9
        assert abs(r.closed_form - hotp_residual(r.eps6, r.t_f, P.omega)) <= 1e-14
        assert abs(r.eq45_literal - r.closed_form) > 0.1  # the printed formula is far off
        assert r.case3_rad == pytest.approx(math.radians(10) * r.closed_form, rel=1e-14)


def test_optimum_history_and_zeros(results):
    opt = results.optimum
    assert results.quintic_zero_times.size == 2
    assert np.min(np.abs(results.quintic_zero_times - opt.t_f)) < 1e-4
    assert opt.eps6 == pytest.approx(0.0, abs=1e-5)
    assert results.paper_optimum_residual == pytest.approx(
        float(hotp_residual(*PAPER_OPTIMUM, P.omega)), abs=1e-15)
    assert results.paper_optimum_residual > 100 * opt.residual_normalized
    assert np.all(np.diff(opt.history) <= 0) and opt.history.size == 61
    it = results.iterations_to(1e-3)
    assert it is not None and opt.history[it] <= 1e-3
    assert it == 0 or opt.history[it - 1] > 1e-3


def test_residual_series_start_at_the_tf_state(results):
    series = results.residual_series
    labels = [s.label for s in series]
    assert any("cubic" in lab for lab in labels) and any("paper" in lab for lab in labels)
    for s in series:
        assert s.t_after[0] == 0.0
        assert np.max(np.abs(s.deviation)) <= s.amplitude_rad * (1 + 1e-12)
    # explicit optimum at the first zero: essentially no vibration
    first = residual_time_series(P, optimum=(0.0, float(results.quintic_zero_times[0])),
                                 n_points=11)
    assert np.max(np.abs(first[0].deviation)) < 1e-14


def test_results_serialise_to_json(results):
    d = results.to_dict()
    text = json.dumps(d, default=json_default)
    back = json.loads(text)
    assert back["optimum"]["seed"] == 0
    assert len(back["table2"]) == 4 and "eq45_literal_normalized" in back["table2"][0]
