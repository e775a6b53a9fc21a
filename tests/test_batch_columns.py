"""The batch as columns (JointParamsBatch, DisturbanceBatch) through the one door.

The Monte Carlo study passes its chunk's plants and disturbances as columns; these tests
hold it to the per-object path it replaced (a sequence of JointParams and of Disturbance):
the same runs, the same packed kernel rows, bit-identical metrics and statuses.
"""

from __future__ import annotations

import numpy as np
import pytest

from flexjoint import simulate
from flexjoint.errors import InvalidParameterError
from flexjoint.models.disturbance import Disturbance, DisturbanceBatch
from flexjoint.models.params import JointParams, JointParamsBatch
from flexjoint.simulation.backends import compiled as cb
from flexjoint.simulation.problem import fastest_mode
from flexjoint.simulation.result import STATUS_MESSAGES, Status
from flexjoint.studies import montecarlo as mc

P = JointParams.paper()


def _inputs(n=24, seed=3, **cfg):
    config = mc.MonteCarloConfig(**cfg)
    return config, mc.sample_inputs(config, P, np.random.default_rng(seed), n)


def test_items_equal_the_per_object_forms():
    config, inputs = _inputs()
    plants = mc.plant_batch(P, inputs)
    dists = mc.disturbance_batch(config, inputs)
    objs = mc.perturbed_plants(P, inputs)
    assert len(plants) == len(objs) == len(dists) == 24
    assert list(plants) == list(objs)
    assert plants[5] == objs[5] and plants[-1] == objs[-1]
    for i in (0, 7, 23):
        assert dists[i] == mc.sample_disturbance(config, inputs, i)
    assert [d.to_dict() for d in dists] == [mc.sample_disturbance(config, inputs, i).to_dict()
                                            for i in range(24)]
    assert plants[2:4][1] == objs[3]
    assert JointParamsBatch.from_params(objs).to_dict() == plants.to_dict()
    again = DisturbanceBatch.from_disturbances(list(dists))
    assert np.array_equal(again.sin_phases, dists.sin_phases)


def test_packed_rows_equal_the_per_object_packing():
    config, inputs = _inputs(n=40)
    dists = mc.disturbance_batch(config, inputs)
    objs = [mc.sample_disturbance(config, inputs, i) for i in range(40)]
    d_cols, st_cols = cb.pack_comb_disturbances(dists, 40)
    d_rows, st_rows = cb.pack_comb_disturbances(tuple(objs), 40)
    assert np.array_equal(d_cols, d_rows)
    assert np.array_equal(st_cols, st_rows)
    # a comb that is not equally spaced is refused by both forms
    w = dists.sin_frequencies.copy()
    w[3, 5] *= 1.01
    bent = DisturbanceBatch(dists.step_amplitude, dists.step_time, dists.sin_amplitudes, w,
                            dists.sin_phases)
    assert cb.pack_comb_disturbances(bent, 40) is None
    assert cb.pack_comb_disturbances(tuple(bent), 40) is None


def test_comb_head_matches_the_kernels():
    from flexjoint._compiled.closed_loop import _COMB_HEAD

    assert cb.COMB_HEAD == _COMB_HEAD


def test_fastest_mode_of_columns():
    _config, inputs = _inputs(n=30)
    assert fastest_mode(mc.plant_batch(P, inputs)) == fastest_mode(
        mc.perturbed_plants(P, inputs))


@pytest.mark.parametrize("law", ["fixed-time", "finite-time"])
@pytest.mark.parametrize("x0", ["on_reference", "rest_at_zero"])
def test_columns_equal_objects_through_simulate(law, x0):
    """The reduced batch of the study: columns and objects give bit-identical metrics."""
    config, inputs = _inputs(n=12, seed=11, t_end=4.0, x0=x0)
    ref = mc.default_reference()
    ctrl = mc.default_controllers()[law]
    kw = mc._simulate_kwargs(config, ref)
    by_cols = simulate(mc.plant_batch(P, inputs), ctrl, ref, model=P,
                       disturbance=mc.disturbance_batch(config, inputs), on_failure="flag",
                       **kw)
    by_objs = simulate(list(mc.perturbed_plants(P, inputs)), ctrl, ref, model=P,
                       disturbance=[mc.sample_disturbance(config, inputs, i)
                                    for i in range(12)], on_failure="flag", **kw)
    assert by_cols.metrics.keys() == by_objs.metrics.keys()
    for k, v in by_cols.metrics.items():
        np.testing.assert_array_equal(v, by_objs.metrics[k], err_msg=k)
    np.testing.assert_array_equal(by_cols.status, by_objs.status)
    assert by_cols.metadata["plant"] == by_objs.metadata["plant"]
    assert by_cols.metadata["disturbance"] == by_objs.metadata["disturbance"]


def test_study_summary_unchanged_by_the_columns(monkeypatch):
    """A whole small study through the columns equals the per-object path it replaced."""
    config = mc.MonteCarloConfig(n_samples=30, chunk_size=16, t_end=4.0)
    new = mc.run_montecarlo(config, seed=5)
    monkeypatch.setattr(mc, "plant_batch", lambda nom, inp: list(mc.perturbed_plants(nom,
                                                                                     inp)))
    monkeypatch.setattr(mc, "disturbance_batch", lambda cfg, inp: [
        mc.sample_disturbance(cfg, inp, i) for i in range(len(inp["K"]))])
    old = mc.run_montecarlo(config, seed=5)
    assert new.summary() == old.summary()
    for k, v in new.samples.items():
        np.testing.assert_array_equal(v, old.samples[k], err_msg=k)


def test_columns_on_the_numpy_path():
    """A backend that needs objects builds them from the columns (the same run)."""
    config, inputs = _inputs(n=3, seed=2, t_end=0.2)
    ref = mc.default_reference()
    ctrl = mc.default_controllers()["fixed-time"].with_sample_time(0.0)
    kw = dict(t_span=(0.0, 0.2), dt=1e-3, model=P, solver="rk4")
    a = simulate(mc.plant_batch(P, inputs), ctrl, ref,
                 disturbance=mc.disturbance_batch(config, inputs), **kw)
    b = simulate(list(mc.perturbed_plants(P, inputs)), ctrl, ref,
                 disturbance=[mc.sample_disturbance(config, inputs, i) for i in range(3)],
                 **kw)
    np.testing.assert_array_equal(a.x, b.x)


@pytest.mark.parametrize("kw, match", [
    (dict(K=[1.0, -2.0], J_m=1.0, J_l=1.0, Mgl=0.0), r"K must be > 0 .*run 1"),
    (dict(K=[1.0, 2.0], J_m=[1.0, 1.0, 1.0], J_l=1.0, Mgl=0.0), "one common length"),
    (dict(K=1.0, J_m=1.0, J_l=1.0, Mgl=0.0), "size=B"),
    (dict(K=[1.0], J_m=1.0, J_l=1.0, Mgl=[-1.0]), "Mgl must be >= 0"),
    (dict(K=[[1.0]], J_m=1.0, J_l=1.0, Mgl=0.0), "1-D array"),
    (dict(K=[1.0, np.nan], J_m=1.0, J_l=1.0, Mgl=0.0), "finite"),
])
def test_plant_columns_refused(kw, match):
    with pytest.raises(InvalidParameterError, match=match):
        JointParamsBatch(**kw)


def test_disturbance_columns_refused():
    with pytest.raises(InvalidParameterError, match="equal lengths"):
        DisturbanceBatch([0.0, 1.0], 0.0, [1.0, 2.0], [1.0], [0.0, 0.0])
    with pytest.raises(InvalidParameterError, match="common length"):
        DisturbanceBatch([0.0, 1.0], [0.0, 1.0, 2.0])
    with pytest.raises(InvalidParameterError, match=">= 0 rad/s"):
        DisturbanceBatch([0.0], 0.0, [1.0], [-1.0])
    assert DisturbanceBatch(size=3).is_zero
    assert DisturbanceBatch(size=2)[1] == Disturbance.none()


def test_batch_size_mismatch_refused():
    config, inputs = _inputs(n=4)
    with pytest.raises(InvalidParameterError, match="batch sizes disagree"):
        simulate(mc.plant_batch(P, inputs), mc.default_controllers()["fixed-time"],
                 mc.default_reference(), model=P,
                 disturbance=mc.disturbance_batch(config, {k: v[:3] for k, v in
                                                           inputs.items()}),
                 t_span=(0.0, 0.1), reduce=True)


# ------------------------------------------------------------------ per-run messages
def _pd():
    from test_simulate_divergence import _PD

    return _PD


def test_full_batch_gives_each_run_its_message():
    PD = _pd()
    ref = mc.default_reference()
    res = simulate(P, [PD(), PD(kp=-25.0), PD()], ref, (0.0, 2.5), solver="rk4", dt=1e-3,
                   on_failure="flag")
    msgs = res.messages
    assert msgs.shape == (3,) and res.status.tolist() == [0, 2, 0]
    assert msgs[0] == msgs[2] == STATUS_MESSAGES[Status.SUCCESS]
    assert msgs[1].startswith("run 1: the loop diverged") and "π rad" in msgs[1]
    # the batch's message names its first failure: the same text
    assert msgs[1] in res.message
    assert res[1].message == msgs[1] and res[0].message == STATUS_MESSAGES[Status.SUCCESS]
    assert res.to_dict(arrays=False)["messages"] == msgs.tolist()


def test_reduced_batch_gives_each_run_its_message():
    PD = _pd()
    ref = mc.default_reference()
    res = simulate(P, [PD(kp=-25.0), PD()], ref, (0.0, 2.5), solver="rk4", dt=1e-3,
                   on_failure="flag", reduce=True)
    assert res.status.tolist() == [2, 0]
    assert res.messages[1] == STATUS_MESSAGES[Status.SUCCESS]
    assert "run 0: the loop diverged" in res.messages[0]
    assert res[0].message == res.messages[0]


def test_in_kernel_reduction_gives_each_run_its_message():
    """A runaway inside the reducing lanes kernel: its run says so, the others succeed."""
    _config, inputs = _inputs(n=6, seed=4, t_end=4.0)
    jm = np.array(inputs["J_m"], dtype=float)
    jm[2] = 0.01        # 1000x below the model's J_m: the sampled loop runs away at once
    inputs = {**inputs, "J_m": jm}
    config = mc.MonteCarloConfig(t_end=4.0)
    res = simulate(mc.plant_batch(P, inputs), mc.default_controllers()["fixed-time"],
                   mc.default_reference(), model=P,
                   disturbance=mc.disturbance_batch(config, inputs), on_failure="flag",
                   **mc._simulate_kwargs(config, mc.default_reference()))
    bad = np.flatnonzero(res.status != 0)
    assert bad.tolist() == [2]
    for i in range(6):
        if i in bad:
            assert res.messages[i].startswith(f"run {i}: ") and "at t=" in res.messages[i]
        else:
            assert res.messages[i] == STATUS_MESSAGES[Status.SUCCESS]


def test_one_run_messages_is_its_message():
    res = simulate(P, mc.default_controllers()["fixed-time"], mc.default_reference(),
                   (0.0, 0.5), reduce=True)
    ok = STATUS_MESSAGES[Status.SUCCESS]
    assert res.messages.shape == () and res.messages.item() == res.message == ok


# ------------------------------------------------------- one controller model per run
def _sweep_plants(n=5):
    return [P.replace(K=k, J_l=jl) for k, jl in zip(np.linspace(90.0, 150.0, n),
                                                    np.linspace(6.0, 10.0, n), strict=True)]


@pytest.mark.parametrize("law", ["fixed-time", "finite-time"])
@pytest.mark.parametrize("columns", [False, True])
def test_model_per_run_equals_runs_alone_reduced(law, columns):
    plants = _sweep_plants()
    seq = JointParamsBatch.from_params(plants) if columns else plants
    ctrl = mc.default_controllers()[law]
    ref = mc.default_reference()
    kw = dict(t_span=(0.0, 4.0), initial_condition="on_reference", reduce=True,
              disturbance=Disturbance.step(0.5, 3.5))
    batch = simulate(seq, ctrl, ref, model=seq, **kw)
    assert "in the kernel" in batch.metadata["reduce"]["where"]
    assert batch.metadata["model"] == [p.to_dict() for p in plants]
    assert batch.metadata["plant_is_model"] is True
    for i, p in enumerate(plants):
        alone = simulate(p, ctrl, ref, **kw)
        for k, v in alone.metrics.items():
            assert batch.metrics[k][i] == v or (np.isnan(v) and np.isnan(batch.metrics[k][i])), k
    # and it is not the nominal model's batch
    nominal = simulate(seq, ctrl, ref, model=P, **kw)
    assert not np.array_equal(nominal.metrics["peak_torque_Nm"], batch.metrics["peak_torque_Nm"])


@pytest.mark.parametrize("solver", ["rk4-zoh-compiled", "rk4-zoh"])
def test_model_per_run_equals_runs_alone_histories(solver):
    plants = _sweep_plants(3)
    ctrl = mc.default_controllers()["fixed-time"]
    ref = mc.default_reference()
    kw = dict(t_span=(0.0, 1.0), solver=solver)
    batch = simulate(plants, ctrl, ref, model=plants, **kw)
    for i, p in enumerate(plants):
        alone = simulate(p, ctrl, ref, **kw)
        np.testing.assert_allclose(batch.x[:, i], alone.x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(batch.u[:, i], alone.u, rtol=1e-12, atol=1e-9)


def test_model_per_run_refused_where_one_model_is_taken():
    plants = _sweep_plants(3)
    ctrl = mc.default_controllers()["fixed-time"]
    ref = mc.default_reference()
    with pytest.raises(InvalidParameterError, match="feedforward='static' takes one"):
        simulate(plants, ctrl, ref, (0.0, 0.5), model=plants, feedforward="static")
    with pytest.raises(InvalidParameterError, match="batch sizes disagree"):
        simulate(plants, ctrl, ref, (0.0, 0.5), model=plants[:2])
    with pytest.raises(InvalidParameterError, match="solver 'scipy' takes one controller"):
        simulate(plants, ctrl, ref, (0.0, 0.5), model=plants, solver="scipy")


@pytest.mark.parametrize("grid", [
    ["plant.K=80:160:5"],                                         # one law, plants vary
    ["plant.K=90:150:3", "controller.kind=fixed-time,finite-time"],  # laws x plants
])
def test_sweep_plant_batch_equals_rows_alone(grid):
    """A plant sweep is one batch per law (model = each run's plant); every row equals
    the row run alone on its own plant."""
    from flexjoint.studies import sweep as sw

    design = sw.design_from_strings(grid=grid, settings=["simulation.duration=3.5"])
    cols = design.rows(0, design.n_runs, None)
    rows = [{k: v[i] for k, v in cols.items()} for i in range(design.n_runs)]
    got = sw._run_group(rows)
    for i, r in enumerate(rows):
        alone = sw._run_plant_group([r], [sw._build_run(r)])
        for k in sw.METRIC_COLUMNS:
            a, b = np.asarray(got[k])[i], np.asarray(alone[k])[0]
            assert a == b or (a != a and b != b), (k, i)


def test_study_rows_carry_each_runs_message():
    from flexjoint.simulation.reduce import METRICS
    from flexjoint.studies.sweep_spec import reduced_rows

    PD = _pd()
    res = simulate(P, [PD(kp=-25.0), PD(), PD(kp=-40.0)], mc.default_reference(), (0.0, 2.5),
                   solver="rk4", dt=1e-3, on_failure="flag", reduce=True)
    rows = reduced_rows(res, 3, METRICS)
    msg = [str(m) for m in rows["message"]]
    assert msg[1] == ""
    assert msg[0].startswith("run 0: ") and msg[2].startswith("run 2: ")
    assert msg[0] != msg[2]                   # each its own time
