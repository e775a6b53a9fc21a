"""Study kernels (metrics reduced in the kernel, cheap disturbance) and the Monte Carlo
integrator choice (issue 13: the studies use simulate's defaults)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import flexjoint as fj
from flexjoint._compiled import closed_loop as cl
from flexjoint._compiled import study_kernels as sk
from flexjoint.analysis import metrics
from flexjoint.errors import InvalidParameterError
from flexjoint.simulation.backends.compiled import pack_disturbance
from flexjoint.studies import montecarlo as mc

P = fj.JointParams.paper()
CFG = mc.MonteCarloConfig(n_samples=6, dt=1e-3, t_end=4.0)
KEYS = ("residual_rad", "convergence_time_s", "peak_torque_Nm", "max_error_rad")


def _inputs(cfg=CFG, seed=3, n=6):
    return mc.sample_inputs(cfg, P, np.random.default_rng(seed), n)


@pytest.fixture(scope="module")
def comb_rows():
    cfg = mc.MonteCarloConfig(n_samples=20)
    inputs = _inputs(cfg, seed=11, n=20)
    _, comb, _, _ = mc._study_pack(P, mc.default_reference(), cfg, inputs)
    direct, _ = mc.packed_disturbances(cfg, inputs)
    return comb, direct


@pytest.mark.slow
def test_comb_disturbance_equals_the_direct_sum(comb_rows):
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

    comb, direct = comb_rows
    ts = np.random.default_rng(0).uniform(0.0, 6.0, 2000)
    worst = 0.0
    for r in range(comb.shape[0]):
        v = both(comb[r], direct[r], ts)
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


@pytest.mark.parametrize("name", ["fixed-time", "finite-time"])
def test_rk4_study_kernel_equals_the_full_buffer_kernel(name):
    """integrator="rk4": the in-kernel metrics with the rotated-phasor disturbance (re-anchored
    every 256 half-steps) equal the metrics reduced from the buffers of closed_loop.rk4_batch
    (17 direct sines per stage) to 1e-9 relative (measured: 3e-13)."""
    cfg = dataclasses.replace(CFG, integrator="rk4")
    inputs = _inputs()
    ctrl = mc.default_controllers()[name]
    a = mc.simulate_chunk_study(ctrl, P, mc.default_reference(), cfg, inputs)
    b = mc.simulate_chunk_compiled(ctrl, P, mc.default_reference(), cfg, inputs)
    for k in KEYS:
        np.testing.assert_allclose(a[k], b[k], rtol=1e-9, atol=1e-15, err_msg=k)
    np.testing.assert_array_equal(a["diverged"], b["diverged"])


def _simulate_metrics(ctrl, cfg, inputs, i, **kw):
    d = mc.sample_disturbance(cfg, inputs, i)
    p = mc.perturbed_plants(P, {k: inputs[k][i:i + 1] for k in mc.PERTURBABLE})[0]
    ref = mc.default_reference()
    r = fj.simulate(p, ctrl, ref, t_span=(0.0, cfg.t_end), model=P, disturbance=d,
                    initial_condition=cfg.x0, **kw)
    e1 = r.e1.reshape(-1)
    conv = metrics.convergence_time(r.t, e1, cfg.tol)
    return r, np.array([metrics.residual_vibration(r.t, r.E.reshape(-1), ref.t_f)[1],
                        np.nan if conv is None else conv, np.max(np.abs(r.tau)),
                        np.max(np.abs(e1))])


@pytest.mark.parametrize("x0", ["on_reference", "rest_at_zero"])
@pytest.mark.parametrize("name", ["fixed-time", "finite-time"])
def test_auto_study_equals_simulate_auto(name, x0):
    """The default study integrators are simulate(solver="auto")'s, called with no solver
    option: dop853-compiled (rms5 norm, rtol 5e-8, atol 5e-10, output every dt; the study
    kernel runs closed_loop.dop853_integrate itself) for the fixed-time law, rk4-compiled at
    dt for the finite-time law. The only difference is the disturbance's evaluation (comb vs
    direct sines, ~1e-14 N·m), which can flip an accepted/rejected step and so moves the
    adaptive metrics at the integrator's own tolerance: equal to 1e-6 relative (measured
    <= 1.3e-7; without noise they are bit-identical, next test); the RK4 ones likewise
    (rotated phasors vs direct sines; measured <= 1.8e-8)."""
    cfg = dataclasses.replace(CFG, x0=x0)
    inputs = _inputs(cfg)
    ctrl = mc.default_controllers()[name]
    study = mc.simulate_chunk_study(ctrl, P, mc.default_reference(), cfg, inputs)
    how = mc.study_integrator(ctrl, cfg)
    assert how["solver"] == ("dop853-compiled" if name == "fixed-time" else "rk4-compiled")
    worst = 0.0
    for i in range(4):
        r, m = _simulate_metrics(ctrl, cfg, inputs, i, dt=cfg.dt)
        assert r.metadata["integrator"] == how["solver"]
        if name == "fixed-time":
            assert r.metadata["error_norm"] == how["error_norm"] == "rms5"
        got = np.array([study[k][i] for k in KEYS])
        np.testing.assert_allclose(got, m, rtol=1e-6,
                                   atol=1e-13)
        worst = max(worst, float(np.max(np.abs(got - m) / np.maximum(np.abs(m), 1e-300))))
    print(f"{name} {x0}: worst relative difference {worst:.2g}")


def test_fixed_time_study_kernel_is_simulate_auto_bit_for_bit_without_noise():
    """With direct-sine-equal disturbances (no band-limited noise: the comb adds nothing but
    the sinusoid's own sin) the study kernel and simulate run the same floating-point
    operations: the metrics are bit-identical."""
    cfg = dataclasses.replace(CFG, noise_rms=0.0)
    inputs = _inputs(cfg)
    ctrl = mc.default_controllers()["fixed-time"]
    study = mc.simulate_chunk_study(ctrl, P, mc.default_reference(), cfg, inputs)
    for i in range(3):
        _, m = _simulate_metrics(ctrl, cfg, inputs, i, dt=cfg.dt)
        got = np.array([study[k][i] for k in KEYS])
        assert got.tobytes() == m.tobytes(), (i, got - m)


@pytest.mark.parametrize("x0", ["on_reference", "rest_at_zero"])
def test_fixed_time_study_against_a_tight_fixed_step_reference(x0):
    """Accuracy of the default fixed-time study integrator: DOPRI5 rtol 5e-9 with dense output
    vs RK4 at dt = 1e-4 on the same 1 ms metric grid: within 2e-5 relative (measured on 8
    samples: residual 3.7e-6 / 7.7e-8 (rest_at_zero), peak torque 1e-7, max |e1| 2.4e-7)."""
    cfg = dataclasses.replace(CFG, x0=x0)
    inputs = _inputs(cfg)
    ctrl = mc.default_controllers()["fixed-time"]
    study = mc.simulate_chunk_study(ctrl, P, mc.default_reference(), cfg, inputs)
    for i in range(3):
        _, m = _simulate_metrics(ctrl, cfg, inputs, i, solver="rk4-compiled", dt=1e-4,
                                 save_every=10)
        got = np.array([study[k][i] for k in KEYS])
        np.testing.assert_allclose(got, m, rtol=2e-5, atol=1e-12)


def test_adaptive_tolerances_are_simulate_auto_defaults():
    from flexjoint.simulation import driver

    # simulate(solver="auto") uses these when it picks dop853-compiled
    assert driver._AUTO_DOP853 == {"rtol": mc.AUTO_RTOL, "atol": mc.AUTO_ATOL,
                                   "error_norm": mc.AUTO_ERROR_NORM}
    assert mc.AUTO_MAX_STEPS == driver._AUTO_MAX_STEPS


def test_study_kernel_flags_divergence_and_collapse_falls_back(monkeypatch):
    """A stiff plant: RK4 at 10 ms diverges (flagged, nan metrics), the adaptive kernel does
    not; with the adaptive step budget exhausted, the run takes the fixed step instead (as
    simulate(solver="auto")): then equal to integrator="rk4"."""
    cfg = mc.MonteCarloConfig(n_samples=3, dt=1e-2, t_end=4.0, step_amplitude=0.0,
                              integrator="rk4")
    inputs = _inputs(cfg, n=3)
    inputs["K"] = np.array([120.0, 1e7, 120.0])
    ctrl = mc.default_controllers()["fixed-time"]
    a = mc.simulate_chunk_study(ctrl, P, mc.default_reference(), cfg, inputs)
    assert a["diverged"].tolist() == [False, True, False]
    assert np.isnan(a["residual_rad"][1]) and np.isfinite(a["residual_rad"][[0, 2]]).all()
    auto = dataclasses.replace(cfg, integrator="auto")
    b = mc.simulate_chunk_study(ctrl, P, mc.default_reference(), auto, inputs)
    assert not b["diverged"].any() and np.isfinite(b["residual_rad"]).all()
    monkeypatch.setattr(mc, "AUTO_MAX_STEPS", 10)
    c = mc.simulate_chunk_study(ctrl, P, mc.default_reference(), auto, inputs)
    for k in (*KEYS, "diverged"):
        np.testing.assert_array_equal(c[k], a[k], err_msg=k)


def test_integrator_is_validated_recorded_and_part_of_the_identity(tmp_path):
    with pytest.raises(InvalidParameterError, match="integrator"):
        mc.MonteCarloConfig(integrator="euler")
    cfg = mc.MonteCarloConfig(n_samples=2, chunk_size=2, dt=5e-3, t_end=4.0)
    ctrls = mc.default_controllers()
    res = mc.run_montecarlo(cfg, seed=1, out_dir=tmp_path / "run")
    d = res.to_dict()
    assert d["integrators"] == {"fixed-time": mc.study_integrator(ctrls["fixed-time"], cfg),
                                "finite-time": mc.study_integrator(ctrls["finite-time"], cfg)}
    assert d["integrators"]["fixed-time"]["solver"] == "dop853-compiled"
    assert d["config"]["integrator"] == "auto"
    other = dataclasses.replace(cfg, integrator="rk4")
    with pytest.raises(Exception, match="(?i)differ|identity|other|different"):
        mc.run_montecarlo(other, seed=1, out_dir=tmp_path / "run", resume=True)


def test_estimate_of_the_study_kernels_does_not_grow_with_steps():
    """No per-step buffer on the study kernels: a 1e-7 s grid costs steps, not memory."""
    from types import SimpleNamespace

    from flexjoint.cli.montecarlo import montecarlo_estimate

    info = SimpleNamespace(workers=1, kind="local")
    ctrls = mc.default_controllers()
    coarse = montecarlo_estimate(mc.MonteCarloConfig(n_samples=3), ctrls,
                                 mc.default_reference(), info)
    fine = montecarlo_estimate(mc.MonteCarloConfig(n_samples=3, dt=1e-7), ctrls,
                               mc.default_reference(), info)
    assert fine.memory_bytes == coarse.memory_bytes < 2**30
    assert fine.total_steps == 10_000 * coarse.total_steps


def test_rk4_integrator_is_the_pre_issue_13_path_bit_for_bit():
    """integrator="rk4" (what reproduce's Monte Carlo uses): the full-buffer kernel, so the
    report's numbers do not move."""
    from flexjoint.studies.runner import chunk_seed_sequence

    cfg = mc.MonteCarloConfig(n_samples=4, chunk_size=4, dt=2e-3, t_end=4.0,
                              integrator="rk4")
    res = mc.run_montecarlo(cfg, seed=5)
    inputs = mc.sample_inputs(cfg, P, np.random.default_rng(chunk_seed_sequence(5, 0)), 4)
    for name, ctrl in mc.default_controllers().items():
        ref = mc.simulate_chunk_compiled(ctrl, P, mc.default_reference(), cfg, inputs)
        for k in KEYS:
            assert res.metric(name, k).tobytes() == ref[k].tobytes(), (name, k)
    assert res.integrators["fixed-time"]["kernel"].startswith("closed_loop.rk4_batch")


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


def test_the_study_model_is_the_continuous_loop_and_says_so():
    """The chunk kernels integrate the continuous loop (they ignore sample_time): the default
    controllers are continuous, a sampled controller is refused by the kernels, run_montecarlo
    runs any controller with sample_time 0 (same numbers as the continuous one) and records
    sample_time_s = 0 for every controller."""
    ctrls = mc.default_controllers()
    assert all(c.sample_time == 0.0 for c in ctrls.values())
    inputs = _inputs(n=2)
    sampled = ctrls["finite-time"].with_sample_time(5e-4)
    for chunk in (mc.simulate_chunk_study, mc.simulate_chunk_compiled):
        with pytest.raises(InvalidParameterError, match="continuous loop but the controller "
                                                         "is sampled"):
            chunk(sampled, P, mc.default_reference(), CFG, inputs)
    cfg = mc.MonteCarloConfig(n_samples=2, chunk_size=2, dt=5e-3, t_end=4.0)
    a = mc.run_montecarlo(cfg, controllers={"finite-time": sampled}, seed=3)
    b = mc.run_montecarlo(cfg, controllers={"finite-time": ctrls["finite-time"]}, seed=3)
    assert a.integrators["finite-time"]["sample_time_s"] == 0.0
    assert a.to_dict() == b.to_dict()
    meta = mc.montecarlo_meta(cfg, P, mc.default_reference(), {"finite-time": sampled})
    assert meta["controllers"]["finite-time"]["sample_time"] == 0.0
