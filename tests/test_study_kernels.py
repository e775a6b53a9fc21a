"""The reducing kernels behind simulate(..., reduce=...) (study_kernels: study_rk4_batch,
study_dop853_batch, study_zoh_batch) and the Monte Carlo study on the one door.

The kernel-reduced metrics are compared with simulation.reduce.reduce_result of the same
run with full histories (the full-buffer kernels of closed_loop, numpy reduction): both
laws, sampled and continuous, batches of plants, disturbances and initial states, and a
diverging run.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import warnings

import numpy as np
import pytest

import flexjoint as fj
from flexjoint._compiled import closed_loop as cl
from flexjoint._compiled import study_kernels as sk
from flexjoint.errors import InvalidParameterError
from flexjoint.simulation.backends.compiled import pack_comb_disturbances, pack_disturbance
from flexjoint.simulation.reduce import METRICS, Reduce, reduce_result
from flexjoint.simulation.result import Status
from flexjoint.studies import montecarlo as mc

P = fj.JointParams.paper()
REF = fj.HOTP(4.2146e-3, 0.6, math.radians(5.0), math.radians(45.0))
PLANTS = [P, P.replace(K=100.0), P.replace(J_m=9.0, Mgl=12.0), P]
#: step + one sine (the comb form evaluates them as the direct rows do, bit for bit), none,
#: a 10 kN·m step (the deflection leaves the envelope: DIVERGED), a step only
DISTS = [fj.Disturbance(step_amplitude=0.5, step_time=0.4, sin_amplitudes=[0.3],
                        sin_frequencies=[5.0], sin_phases=[0.2]),
         fj.Disturbance.none(), fj.Disturbance(step_amplitude=1e4, step_time=0.3),
         fj.Disturbance(step_amplitude=-0.7, step_time=0.25)]
X0 = np.zeros((4, 4))
X0[3] = [0.05, 0.0, 0.1, 0.0]               # a batch of initial states


def _law(name, sample_time):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", fj.DoubtfulSettingWarning)
        cls = fj.FixedTimeNTSMC if name == "fixed-time" else fj.FiniteTimeNTSMC
        return cls(sample_time=sample_time)


# ---------------------------------------------------------- kernel == numpy definition
@pytest.mark.parametrize("name", ["fixed-time", "finite-time"])
@pytest.mark.parametrize(("sample_time", "solver", "kernel"), [
    (5e-4, "auto", "lanes.study_zoh_batch_lanes"),
    (0.0, "rk4-compiled", "study_kernels.study_rk4_batch"),
    (0.0, "auto", None),             # fixed-time: dop853 (adaptive); finite-time: rk4
])
def test_kernel_reduced_metrics_equal_reduce_result_of_the_full_run(name, sample_time,
                                                                      solver, kernel):
    """≤ 1e-12 relative (measured ≤ 3e-15: the IAE's and the chattering's sums in another
    order; RK4's rotated phasors of the sine differ from the direct sine by rounding),
    the same nan pattern, the same status, the same convergence times."""
    ctrl = _law(name, sample_time)
    kw = dict(model=P, disturbance=DISTS, x0=X0, t_span=(0.0, 1.2), solver=solver,
              on_failure="flag", dt=1e-3 if sample_time == 0 else None)
    red = fj.simulate(PLANTS, ctrl, REF, reduce=Reduce(tol=1e-3), **kw)
    full = fj.simulate(PLANTS, ctrl, REF, **kw)
    want = reduce_result(full, Reduce(tol=1e-3))
    if kernel is None:
        kernel = ("study_kernels.study_dop853_batch" if name == "fixed-time" else
                  "study_kernels.study_rk4_batch")
    assert red.metadata["reduce"]["where"] == f"in the kernel ({kernel})"
    assert red.metadata["integrator"] == full.metadata["integrator"]
    np.testing.assert_array_equal(red.status, full.status)
    assert red.status.tolist() == [0, 0, int(Status.DIVERGED), 0]
    assert red.diverged.tolist() == [False, False, True, False]
    for k in METRICS:
        a, b = red.metrics[k], want[k]
        np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=k)
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=0.0, err_msg=k)
    np.testing.assert_array_equal(red.metrics["convergence_time_s"],
                                  want["convergence_time_s"])
    assert "run 2: the loop diverged" in red.message


def test_kernel_reduction_of_one_run_and_of_a_bounded_state():
    ctrl = _law("finite-time", 5e-4)
    one = fj.simulate(P, ctrl, REF, (0.0, 1.0), reduce=True)
    full = fj.simulate(P, ctrl, REF, (0.0, 1.0))
    assert all(isinstance(v, float) for v in one.metrics.values())
    for k, v in reduce_result(full).items():
        assert one.metrics[k] == pytest.approx(float(v), rel=1e-12, abs=0.0, nan_ok=True)
    # a state past max_abs_state: the kernels' own bound, DIVERGED, raises by default
    with pytest.raises(fj.SimulationDivergedError, match="max_abs_state 0.5"):
        fj.simulate(P, ctrl, REF, (0.0, 1.0), reduce=True, max_abs_state=0.5)
    r = fj.simulate(P, ctrl, REF, (0.0, 1.0), reduce=True, max_abs_state=0.5,
                    on_failure="flag")
    assert r.diverged and all(math.isnan(v) for v in r.metrics.values())


def test_other_problems_are_reduced_by_the_driver_with_the_same_numbers():
    """A feed-forward, a batch of plans and a non-comb disturbance take the generic path
    (full histories, reduced by the driver)."""
    ctrl = _law("fixed-time", 5e-4)
    odd = fj.Disturbance(sin_amplitudes=[0.1, 0.2, 0.05], sin_frequencies=[1.0, 3.0, 7.0],
                         sin_phases=[0.0, 0.1, 0.2])
    assert pack_comb_disturbances([odd], 1) is None
    for kw in (dict(feedforward="static"), dict(disturbance=odd)):
        red = fj.simulate(P, ctrl, REF, (0.0, 0.8), reduce=True, **kw)
        assert red.metadata["reduce"]["where"].startswith("driver")
        want = reduce_result(fj.simulate(P, ctrl, REF, (0.0, 0.8), **kw))
        for k in METRICS:
            assert red.metrics[k] == pytest.approx(float(want[k]), rel=0, abs=0, nan_ok=True)


def test_auto_fallback_reruns_only_the_collapsed_runs_with_the_fixed_step():
    """A step budget the stiff plant exhausts (the nominal ones do not): only that run is
    re-run with rk4-compiled at dt; it equals the fixed-step run of that plant."""
    ctrl = _law("fixed-time", 0.0)
    plants = [P, P.replace(K=1e5), P]
    kw = dict(model=P, t_span=(0.0, 1.2), dt=1e-3, options={"max_steps": 200})
    r = fj.simulate(plants, ctrl, REF, reduce=True, **kw)
    assert r.fallback_runs.tolist() == [False, True, False] and r.success
    assert "adaptive step collapsed" in r.fallback and "in 1 of 3 runs" in r.fallback
    assert "rk4-compiled at dt 0.001" in r.message
    alone = fj.simulate(plants[1], ctrl, REF, (0.0, 1.2), model=P, dt=1e-3,
                        solver="rk4-compiled", reduce=True)
    auto = fj.simulate(plants[0], ctrl, REF, (0.0, 1.2), model=P, dt=1e-3, reduce=True,
                       options={"max_steps": 200})
    for k in METRICS:
        assert r.metrics[k][1] == alone.metrics[k] or math.isnan(alone.metrics[k])
        assert r.metrics[k][0] == auto.metrics[k] or math.isnan(auto.metrics[k])


# ------------------------------------------------------------------- the comb rows
def test_comb_rows_of_disturbances_equal_pack_comb_and_the_direct_sum():
    cfg = mc.MonteCarloConfig(n_samples=5)
    inputs = mc.sample_inputs(cfg, P, np.random.default_rng(11), 5)
    dists = [mc.sample_disturbance(cfg, inputs, i) for i in range(5)]
    D, ST = pack_comb_disturbances(dists, 5)
    w = 2 * math.pi * np.linspace(*cfg.noise_band, cfg.noise_components)
    m = cfg.noise_components
    ref = sk.pack_comb(inputs["step_amplitude_Nm"], inputs["step_time_s"], cfg.sin_amplitude,
                       inputs["sin_frequency_rad_s"], inputs["sin_phase_rad"],
                       cfg.noise_rms * math.sqrt(2.0 / m), w, inputs["noise_phases_rad"])
    np.testing.assert_allclose(D, ref, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(ST, np.where(inputs["step_amplitude_Nm"] != 0,
                                               inputs["step_time_s"], math.inf))


@pytest.mark.slow
def test_comb_disturbance_equals_the_direct_sum():
    """Horner in e^{iΔω t} (two chains) vs 17 direct sines (closed_loop.disturbance_eval)
    over the study's span: below 1e-13 N·m (the direct sum rounds |ω t| ~ 750 rad itself)."""
    from numba import njit

    @njit(cache=False)
    def both(comb, direct, ts):
        out = np.empty((ts.size, 2))
        for i in range(ts.size):
            out[i, 0] = sk.comb_disturbance(ts[i], comb, True)
            out[i, 1] = cl.disturbance_eval(ts[i], direct, True)
        return out

    cfg = mc.MonteCarloConfig(n_samples=20)
    inputs = mc.sample_inputs(cfg, P, np.random.default_rng(11), 20)
    dists = [mc.sample_disturbance(cfg, inputs, i) for i in range(20)]
    comb, _ = pack_comb_disturbances(dists, 20)
    ts = np.random.default_rng(0).uniform(0.0, 6.0, 2000)
    worst = 0.0
    for r, d in enumerate(dists):
        direct, _ = pack_disturbance(d)
        v = both(comb[r], direct, ts)
        worst = max(worst, float(np.max(np.abs(v[:, 0] - v[:, 1]))))
        assert np.max(np.abs(v[:, 1])) > 0.1                  # a real signal
    assert worst < 1e-13, worst


@pytest.mark.slow
def test_comb_handles_odd_even_and_tiny_component_counts():
    """m = 0..5 noise components: same as the direct sum (both Horner chains, empty ones)."""
    from numba import njit

    @njit(cache=False)
    def ev(row, t):
        return sk.comb_disturbance(t, row, False)

    rng = np.random.default_rng(1)
    for m in range(6):
        w = 2 * math.pi * np.linspace(1.0, 20.0, m)
        ph = rng.uniform(0, 2 * math.pi, (1, m))
        row = sk.pack_comb(0.5, 1.0, 0.3, 2.0, 0.7, 0.05, w, ph)[0]
        d = fj.Disturbance(step_amplitude=0.5, step_time=1.0,
                           sin_amplitudes=[0.3] + [0.05] * m,
                           sin_frequencies=[2.0] + w.tolist(),
                           sin_phases=[0.7] + ph[0].tolist())
        direct, _ = pack_disturbance(d)
        for t in (0.0, 0.37, 2.5, 5.9):
            assert ev(row, t) == pytest.approx(cl.disturbance_eval(t, direct, False),
                                               abs=1e-14), (m, t)


def test_pack_comb_refuses_unequal_spacing():
    with pytest.raises(ValueError, match="equally spaced"):
        sk.pack_comb(0.0, 1.0, 0.0, 1.0, 0.0, 0.1, [1.0, 2.0, 4.0], np.zeros((1, 3)))


def test_sincos_is_libm_to_one_ulp():
    """closed_loop.sincos (fdlibm kernels, two-part π/2 reduction) vs numpy's sin/cos on
    [-2000, 2000] rad and near the quadrant boundaries: within 1.2e-16 (measured 1.1e-16)."""
    from numba import njit

    @njit(cache=False)
    def ev(x):
        out = np.empty((x.size, 2))
        for i in range(x.size):
            out[i, 0], out[i, 1] = cl.sincos(x[i])
        return out

    rng = np.random.default_rng(4)
    k = np.arange(-1200, 1200)
    x = np.concatenate([rng.uniform(-2000.0, 2000.0, 200_000), rng.uniform(-1.0, 1.0, 20_000),
                        k * (math.pi / 4), k * (math.pi / 2) + 1e-9, [0.0, -0.0, 1e-300]])
    v = ev(x)
    assert np.max(np.abs(v[:, 0] - np.sin(x))) <= 1.2e-16
    assert np.max(np.abs(v[:, 1] - np.cos(x))) <= 1.2e-16


# ------------------------------------------------------------- Monte Carlo on the door
def test_the_study_does_not_reach_the_kernels_itself():
    import ast

    tree = ast.parse(inspect.getsource(mc))
    mods = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    mods |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert not {m for m in mods if m and ("_compiled" in m or m.startswith("numba"))}, mods
    assert "pack_" not in inspect.getsource(mc)
    for gone in ("simulate_chunk_compiled", "simulate_chunk_study", "_study_pack",
                 "packed_disturbances", "AUTO_RTOL", "_static_link_angle",
                 "STUDY_SAMPLE_TIME"):
        assert not hasattr(mc, gone), gone


def test_the_study_uses_the_controllers_sample_time_and_records_it():
    ctrls = mc.default_controllers()
    assert all(c.sample_time == 5e-4 for c in ctrls.values())
    cfg = mc.MonteCarloConfig(n_samples=2, chunk_size=2, dt=1e-3, t_end=4.0)
    res = mc.run_montecarlo(cfg, seed=3)
    for name in ctrls:
        it = res.integrators[name]
        assert it["sample_time_s"] == 5e-4 and it["solver"] == "rk4-zoh-compiled"
        assert it["reduce"] == "in the kernel (lanes.study_zoh_batch_lanes)"
    cont = {"finite-time": ctrls["finite-time"].with_sample_time(0.0)}
    b = mc.run_montecarlo(cfg, controllers=cont, seed=3)
    assert b.integrators["finite-time"]["sample_time_s"] == 0.0
    assert b.integrators["finite-time"]["solver"] == "rk4-compiled"
    assert b.to_dict()["summary"] != res.to_dict()["summary"]   # another controller model
    meta = mc.montecarlo_meta(cfg, P, mc.default_reference(), cont)
    assert meta["controllers"]["finite-time"]["sample_time"] == 0.0


def test_integrator_is_validated_recorded_and_part_of_the_identity(tmp_path):
    with pytest.raises(InvalidParameterError, match="integrator"):
        mc.MonteCarloConfig(integrator="euler")
    cfg = mc.MonteCarloConfig(n_samples=2, chunk_size=2, dt=5e-3, t_end=4.0)
    ctrls = {"fixed-time": mc.default_controllers()["fixed-time"].with_sample_time(0.0)}
    res = mc.run_montecarlo(cfg, seed=1, out_dir=tmp_path / "run", controllers=ctrls)
    d = res.to_dict()
    assert d["integrators"]["fixed-time"]["solver"] == "dop853-compiled"
    assert d["integrators"]["fixed-time"]["error_norm"] == "rms5"
    assert d["integrators"]["fixed-time"]["reduce"] == (
        "in the kernel (study_kernels.study_dop853_batch)")
    assert d["config"]["integrator"] == "auto"
    other = dataclasses.replace(cfg, integrator="rk4")
    assert mc.integrators_of(other, mc.default_reference(), ctrls)["fixed-time"][
        "solver"] == "rk4-compiled"
    with pytest.raises(Exception, match="(?i)differ|identity|other|different"):
        mc.run_montecarlo(other, seed=1, out_dir=tmp_path / "run", resume=True,
                          controllers=ctrls)


def test_estimate_of_the_study_kernels_does_not_grow_with_steps():
    """No per-step buffer on the reducing kernels: a 1e-7 s grid costs steps, not memory."""
    from types import SimpleNamespace

    from flexjoint.cli.montecarlo import montecarlo_estimate

    info = SimpleNamespace(workers=1, kind="local")
    ctrls = {k: c.with_sample_time(0.0) for k, c in mc.default_controllers().items()}
    coarse = montecarlo_estimate(mc.MonteCarloConfig(n_samples=3), ctrls,
                                 mc.default_reference(), info)
    fine = montecarlo_estimate(mc.MonteCarloConfig(n_samples=3, dt=1e-7), ctrls,
                               mc.default_reference(), info)
    assert fine.memory_bytes == coarse.memory_bytes < 2**30
    assert fine.total_steps == 10_000 * coarse.total_steps
