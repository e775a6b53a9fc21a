"""The derived fixed-time bounds, the §4.2 experiment layer and the sampled-control backend."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flexjoint import JointParams, simulate
from flexjoint.analysis import metrics as M
from flexjoint.experiments.section42 import (
    paper_fixed_time,
    paper_reference,
    run_scenarios,
    run_sweep,
)

P = JointParams.paper()


@pytest.mark.parametrize("T_s", [1.0, 2.0])
def test_time_bounds_phases_against_direct_integration(T_s):
    c = paper_fixed_time(T_s)
    b = c.time_bounds(1e-3)
    # phase 3: on s = 0, ė1 = -c (f(e1) + e1^{1+α}) from ξ down to tol
    ev = lambda t, e: e[0] - 1e-3  # noqa: E731
    ev.terminal = True
    rhs = lambda t, e: [-c.c * (float(c.fe1_value(e[0])) + e[0] ** (1 + c.alpha))]  # noqa: E731
    sol = solve_ivp(rhs, (0, 20), [c.xi], events=ev, rtol=1e-11, atol=1e-14)
    assert b["inside_s"] == pytest.approx(sol.t_events[0][0], abs=1e-6)
    # phase 2 supremum: from a huge |e1| down to ξ
    ev2 = lambda t, e: e[0] - c.xi  # noqa: E731
    ev2.terminal = True
    sol2 = solve_ivp(rhs, (0, 20), [1e8], events=ev2, rtol=1e-11, atol=1e-12, method="LSODA")
    assert sol2.t_events[0][0] == pytest.approx(b["sliding_outside_s"], abs=1e-4)
    assert b["sliding_outside_s"] < T_s - c.T_e
    assert b["region_bound_s"] == pytest.approx(T_s + b["sliding_outside_s"], abs=1e-15)
    assert b["convergence_bound_s"] > b["region_bound_s"] > b["paper_claim_s"] == T_s


@pytest.mark.slow
def test_sweep_times_respect_the_derived_bound():
    sw = run_sweep(e1_0_rad=[0.01, 0.1, 2.0], duration=3.0, dt=1e-3, save_every=1)
    b = sw.bounds
    assert np.all(np.isfinite(sw.convergence_time_fixed_s))
    assert np.all(sw.convergence_time_fixed_s <= b["convergence_bound_s"])
    assert np.all(sw.region_time_fixed_s <= b["region_bound_s"])
    assert np.all(sw.reaching_time_fixed_s <= b["reaching_s"])
    # the finite-time controller slows down with the initial error (no fixed-time bound)
    fin = sw.convergence_time_finite_s
    assert fin[0] < fin[1] and (np.isnan(fin[2]) or fin[2] > fin[1])
    rows = sw.table()
    assert len(rows) == 3 and rows[0]["e1_0_rad"] == 0.01
    assert sw.to_dict()["bounds"] == b


@pytest.mark.slow
def test_scenarios_structure_and_consistency():
    S = run_scenarios(eta0_deg=(15.0,), T_s_values=(1.0,), duration=3.5, dt=1e-3, save_every=1)
    assert [r.controller for r in S.runs] == ["fixed-time", "finite-time"]
    fx = S.find("fixed-time", 15.0, 1.0)
    assert fx.result.e1[0] == pytest.approx(math.radians(15.0), abs=1e-15)
    direct = simulate(P, paper_fixed_time(1.0).with_sample_time(0.0), paper_reference(15.0),
                      t_span=(0.0, 3.5), dt=1e-3)        # the continuous loop, as the scenario
    assert fx.metrics["convergence_time_s"] == M.convergence_time(direct.t, direct.e1)
    assert fx.metrics["peak_motor_torque_Nm"] == pytest.approx(
        float(np.max(np.abs(direct.tau))), abs=1e-9)
    row = S.table()[1]
    assert row["T_s_s"] is None and row["label"].startswith("finite-time")
    with pytest.raises(ValueError, match="no run"):
        S.find("fixed-time", 5.0, 1.0)


def test_sampled_control_backend_is_first_order_and_close_to_rk4():
    ref = paper_reference(15.0)
    c = paper_fixed_time(1.0)
    fine = simulate(P, c.with_sample_time(0.0), ref, t_span=(0.0, 0.4), dt=4e-5,
                    save_every=250, solver="rk4")           # the continuous loop
    errs = []
    for dt in (2e-3, 1e-3, 5e-4):
        r = simulate(P, c.with_sample_time(dt), ref, t_span=(0.0, 0.4), dt=dt,
                     solver="rk4-zoh", save_every=int(round(1e-2 / dt)))
        errs.append(np.max(np.abs(r.e1 - fine.e1)))
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all((ratios > 1.7) & (ratios < 2.3)), (errs, ratios)
    assert errs[-1] < 1e-3
