"""Metrics against closed forms on synthetic signals, and the JSON summary of a run."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from flexjoint import HOTP, FiniteTimeNTSMC, InvalidParameterError, JointParams, simulate
from flexjoint.analysis import metrics as M


def test_first_time_below_on_exponential():
    t = np.linspace(0.0, 10.0, 10_001)
    y = np.exp(-t)
    got = M.convergence_time(t, y, tol=1e-3)
    k = int(np.ceil(math.log(1e3) / 1e-3 - 1e-9))      # first sample with e^{-t} < 1e-3
    if np.exp(-t[k]) >= 1e-3:
        k += 1
    assert got == pytest.approx(t[k], abs=1e-12)
    assert got == pytest.approx(math.log(1e3), abs=1e-3)


def test_first_time_below_requires_staying_below():
    t = np.linspace(0.0, 4.0, 401)
    y = np.where((t > 1.0) & (t < 2.0), 0.0, 1.0) * np.exp(-t)   # dips, then comes back
    assert M.convergence_time(t, y, tol=1e-3) is None             # never settles
    y2 = np.where(t >= 2.5, 0.0, 1.0)
    assert M.reaching_time(t, y2, tol=0.5) == pytest.approx(2.5, abs=1e-12)
    assert M.convergence_time(t, np.zeros_like(t)) == 0.0
    batch = np.stack([y, y2], axis=1)
    out = M.first_time_below(t, batch, 1e-3)
    assert np.isnan(out[0]) and out[1] == pytest.approx(2.5, abs=1e-12)


def test_residual_vibration_mean_and_amplitude():
    t = np.linspace(0.0, 10.0, 100_001)
    E = np.where(t >= 3.0, -0.05 + 0.002 * np.sin(2 * math.pi * t), 1.0)
    mean, amp = M.residual_vibration(t, E, 3.0)
    assert mean == pytest.approx(-0.05, abs=1e-6)
    assert amp == pytest.approx(0.002, abs=1e-9)
    with pytest.raises(InvalidParameterError, match="after the end of the record"):
        M.residual_vibration(t, E, 11.0)


def test_chattering_index_and_iae_closed_forms():
    t = np.linspace(0.0, math.pi, 20_001)
    assert M.chattering_index(np.sin(2 * t)) == pytest.approx(4.0, abs=1e-8)   # TV over 1 period
    assert M.iae(t, np.sin(t)) == pytest.approx(2.0, abs=1e-7)
    assert M.iae(t, -np.sin(t)) == pytest.approx(2.0, abs=1e-7)
    assert M.peak_abs(np.array([0.1, -3.0, 2.0])) == 3.0
    assert M.peak_abs(np.array([5.0, -3.0, 2.0]), t=np.arange(3.0), t_min=1.0) == 3.0


def test_metric_input_validation():
    t = np.linspace(0, 1, 11)
    with pytest.raises(InvalidParameterError, match="time axis first with 11 samples"):
        M.convergence_time(t, np.zeros(5))
    with pytest.raises(InvalidParameterError, match="tol must be > 0"):
        M.convergence_time(t, np.zeros(11), tol=0.0)
    with pytest.raises(InvalidParameterError, match="strictly increasing"):
        M.iae(t[::-1], np.zeros(11))


@pytest.mark.slow
def test_tracking_metrics_of_a_run_is_json_and_consistent():
    ref = HOTP(4.2146e-3, 2.928, math.radians(5.0), math.radians(45.0))
    r = simulate(JointParams.paper(), FiniteTimeNTSMC(), ref, t_span=(0.0, 3.5), dt=1e-3)
    m = M.tracking_metrics(r)
    for key in ("convergence_time_s", "reaching_time_s", "peak_control_input",
                "peak_motor_torque_Nm", "residual_vibration_mean_rad",
                "residual_vibration_amplitude_rad", "chattering_index", "iae"):
        assert key in m
    json.dumps(m, allow_nan=False)
    assert m["peak_motor_torque_Nm"] == pytest.approx(10.0 * m["peak_control_input"], abs=1e-9)
    assert m["t_f_s"] == 2.928
    ct = m["convergence_time_s"]
    assert ct is not None and np.all(np.abs(r.e1[r.t >= ct]) < 1e-3)
    assert np.abs(r.e1[r.t < ct][-1]) >= 1e-3
    with pytest.raises(InvalidParameterError, match="index a batched result"):
        M.tracking_metrics(simulate(JointParams.paper(), FiniteTimeNTSMC(), [ref, ref],
                                    t_span=(0.0, 0.1), dt=1e-3))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_series_are_rejected_not_reported_as_never(bad):
    t = np.linspace(0.0, 1.0, 11)
    y = np.zeros(11)
    y[4] = bad
    for call in (lambda: M.convergence_time(t, y), lambda: M.residual_vibration(t, y, 0.0),
                 lambda: M.peak_abs(y), lambda: M.chattering_index(y), lambda: M.iae(t, y)):
        with pytest.raises(InvalidParameterError, match=r"must be finite.*index \(4,\)"):
            call()
