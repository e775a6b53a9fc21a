"""Monte Carlo study, experiments/beyond.py and the compare/montecarlo CLI (issue 6)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from flexjoint import JointParams
from flexjoint.cli import main
from flexjoint.errors import InvalidParameterError, InvalidTypeError, UnknownOptionError
from flexjoint.studies.montecarlo import (
    MonteCarloConfig,
    default_controllers,
    default_reference,
    run_montecarlo,
    sample_disturbance,
    sample_inputs,
    simulate_perturbed,
)
from flexjoint.studies.runner import chunk_seed_sequence

P = JointParams.paper()
SMALL = {"n_samples": 6, "chunk_size": 3, "dt": 2e-3, "t_end": 4.0}


@pytest.mark.slow
def test_seeded_reproducibility_in_memory_on_disk_and_resume(tmp_path):
    cfg = MonteCarloConfig(**SMALL)
    ctrl = {"finite-time": default_controllers()["finite-time"]}
    a = run_montecarlo(cfg, seed=7, controllers=ctrl)
    b = run_montecarlo(cfg, seed=7, controllers=ctrl)
    c = run_montecarlo(cfg, seed=8, controllers=ctrl)
    d = run_montecarlo(cfg, seed=7, controllers=ctrl, out_dir=tmp_path / "run")
    e = run_montecarlo(cfg, seed=7, controllers=ctrl, out_dir=tmp_path / "run", resume=True)
    assert e.chunks == {"reused": [0, 1], "computed": []}
    assert e.to_dict() == d.to_dict()  # no bookkeeping in the summary (issue 14)
    for key, v in a.samples.items():
        np.testing.assert_array_equal(v, b.samples[key])
        np.testing.assert_array_equal(v, d.samples[key])
        np.testing.assert_array_equal(v, e.samples[key])
    assert not np.array_equal(a.samples["K"], c.samples["K"])
    assert a.seed == 7 and a.to_dict()["seed"] == 7
    json.dumps(a.to_dict(samples=True), allow_nan=True)


def test_nominal_plant_matches_shared_simulator():
    """Zero spread: controller model = plant, so the vectorised Monte Carlo integrator must
    reproduce flexjoint.simulation.driver (RK4, same step, same disturbance) to rounding."""
    from flexjoint.analysis import metrics
    from flexjoint.simulation import simulate

    cfg = MonteCarloConfig(spread=0.0, **SMALL)
    ref = default_reference()
    rng = np.random.default_rng(chunk_seed_sequence(3, 0))
    inputs = sample_inputs(cfg, P, rng, 2)
    for name, ctrl in default_controllers().items():
        mine = simulate_perturbed(ctrl, P, ref, cfg, inputs)
        for i in range(2):
            r = simulate(P, ctrl, ref, t_span=(0.0, cfg.t_end), dt=cfg.dt,
                         initial_condition="on_reference", solver="auto-fixed",
                         disturbance=sample_disturbance(cfg, inputs, i))
            E = r.x[:, 0] - r.x[:, 2]
            assert mine["residual_rad"][i] == pytest.approx(
                metrics.residual_vibration(r.t, E, ref.t_f)[1], abs=1e-10), name
            assert mine["peak_torque_Nm"][i] == pytest.approx(np.max(np.abs(r.tau)),
                                                              abs=1e-8), name
            assert mine["max_error_rad"][i] == pytest.approx(np.max(np.abs(r.e1)),
                                                             abs=1e-10), name


@pytest.mark.slow
def test_eq18_command_makes_closed_loop_match_closed_form():
    """With the eq. 18 command (measured η) the nominal closed loop realises eq. 17: the
    oscillation of E = η − ϑ = η − ϑ̃_f − (Mgl/K) sin η after the plan has amplitude
    (1 − (Mgl/K) cos ηf)·|Δ|·|F(ω₀)| (closed form), for polynomial and flatness plans."""
    from flexjoint.analysis.robustness import plan_transform
    from flexjoint.trajectories import quintic
    from flexjoint.trajectories.flatness import FlatnessTrajectory

    eta0, etaf = math.radians(10.0), math.radians(45.0)
    cfg = MonteCarloConfig(n_samples=1, spread=0.0, step_amplitude=0.0, sin_amplitude=0.0,
                           noise_rms=0.0, t_end=7.0, command="eq18")
    inputs = sample_inputs(cfg, P, np.random.default_rng(0), 1)
    # the continuous idealisation: eq. 17 is a statement of the continuous loop
    ctrl = default_controllers()["fixed-time"].with_sample_time(0.0)
    g = P.Mgl / P.K
    for tr in (quintic(3.0, eta0, etaf), FlatnessTrajectory(3.0, eta0, etaf, params=P)):
        r = simulate_perturbed(ctrl, P, tr, cfg, inputs)
        expect = (1 - g * math.cos(etaf)) * (etaf - eta0) * float(abs(plan_transform(tr, P.omega)))
        assert r["residual_rad"][0] == pytest.approx(expect, abs=1e-6)
        assert r["max_error_rad"][0] <= 1e-8
    # the paper's "plan" command leaves the gravity term: a larger residual for the quintic
    plain = simulate_perturbed(ctrl, P, quintic(3.0, eta0, etaf),
                               MonteCarloConfig(n_samples=1, spread=0.0, step_amplitude=0.0,
                                                sin_amplitude=0.0, noise_rms=0.0, t_end=7.0),
                               inputs)
    assert plain["residual_rad"][0] > 2 * expect


def test_parameter_sampling_ranges():
    rng = np.random.default_rng(0)
    cfg = MonteCarloConfig(spread=0.2, perturb=("K", "J_l"))
    s = sample_inputs(cfg, P, rng, 2000)
    assert np.all(np.abs(s["K"] / P.K - 1) <= 0.2) and np.all(s["J_m"] == P.J_m)
    assert np.std(s["J_l"] / P.J_l) == pytest.approx(0.2 / math.sqrt(3), rel=0.1)
    cfg_n = MonteCarloConfig(spread=0.2, distribution="normal")
    s = sample_inputs(cfg_n, P, rng, 4000)
    f = s["Mgl"] / P.Mgl - 1
    assert np.all(np.abs(f) <= 0.3 + 1e-12)
    assert np.std(f) == pytest.approx(0.1, rel=0.1)
    assert np.all(np.abs(s["step_amplitude_Nm"]) <= cfg.step_amplitude)


def test_model_error_changes_the_residual():
    cfg = MonteCarloConfig(spread=0.2, **SMALL)
    res = run_montecarlo(cfg, seed=1, controllers={"fixed-time":
                                                   default_controllers()["fixed-time"]})
    r = res.metric("fixed-time", "residual_rad")
    assert np.all(np.isfinite(r)) and np.ptp(r) > 1e-3
    summ = res.summary()["fixed-time"]["residual_rad"]
    assert summ["p5"] <= summ["p50"] <= summ["p95"] <= summ["max"]
    h = res.histograms(bins=5)["fixed-time"]["residual_rad"]
    assert sum(h["counts"]) == cfg.n_samples and len(h["edges"]) == 6


@pytest.mark.parametrize(
    "kwargs, exc, text",
    [
        ({"spread": 1.0}, InvalidParameterError, "spread"),
        ({"distribution": "cauchy"}, InvalidParameterError, "distribution"),
        ({"perturb": ("K", "Jl")}, UnknownOptionError, "J_l"),
        ({"n_samples": 0}, InvalidParameterError, "n_samples"),
        ({"dt": 0.5}, InvalidParameterError, "dt"),
        ({"noise_rms": -1.0}, InvalidParameterError, "noise_rms"),
        ({"x0": "zero"}, InvalidParameterError, "x0"),
        ({"command": "eq17"}, InvalidParameterError, "command"),
    ],
)
def test_bad_config(kwargs, exc, text):
    with pytest.raises(exc, match=text):
        MonteCarloConfig(**kwargs)


def test_bad_run_arguments():
    with pytest.raises(InvalidParameterError, match="t_end"):
        run_montecarlo(MonteCarloConfig(t_end=2.0, n_samples=1))
    with pytest.raises(InvalidTypeError, match="config"):
        run_montecarlo({"n_samples": 3})
    with pytest.raises(InvalidParameterError, match="seed"):
        run_montecarlo(MonteCarloConfig(**SMALL), seed=-1)


# ------------------------------------------------------------------ experiments + CLI
@pytest.mark.slow
def test_beyond_summary_quick_is_json_ready():
    from flexjoint.experiments.beyond import PLANNER_NAMES, beyond_summary

    out = beyond_summary(quick=True)
    text = json.dumps(out, allow_nan=False)
    assert "montecarlo" in out and len(text) > 1000
    assert {r["controller"] for r in out["montecarlo"]["summary"]} == {"fixed-time",
                                                                        "finite-time"}
    # the study's model (each controller's own sample time: the 2 kHz default), recorded
    assert out["montecarlo"]["sample_time_s"] == {"fixed-time": 5e-4, "finite-time": 5e-4}
    assert len(out["sensitivity_normalised"]) == len(out["table"])
    names = [r["planner"] for r in out["table"]]
    assert names == list(PLANNER_NAMES)
    rows = {r["planner"]: r for r in out["table"]}
    for n in ("flatness", "zvd-quintic", "robust-9", "zero-residual-7", "zv-step"):
        assert rows[n]["residual_nominal_normalised"] <= 1e-10
    assert rows["ei-step"]["residual_nominal_normalised"] == pytest.approx(0.05, abs=1e-12)
    assert rows["hotp-best"]["eps6"] <= 1e-6
    assert rows["zvd-step"]["peak_torque_Nm"] is None  # unbounded ideal torque
    assert rows["zvd-quintic"]["shaper_duration_s"] == pytest.approx(2 * math.pi / P.omega)
    assert rows["zvd-quintic"]["duration_s"] == pytest.approx(3.0)
    # the min-max plan beats the robust one on its band, and the robust one the quintic
    assert (rows["minimax-9"]["residual_band10_max_normalised"]
            < rows["robust-9"]["residual_band10_max_normalised"]
            < rows["quintic"]["residual_band10_max_normalised"])


@pytest.mark.slow
def test_cli_compare_json_and_files(tmp_path, capsys):
    assert main(["compare", "--tf", "3", "--json", "--out", str(tmp_path)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["t_f_s"] == 3.0 and len(out["table"]) >= 10
    for f in ("comparison.json", "table.csv", "sensitivity.png", "torque.png",
              "resolved_config.toml"):
        assert (tmp_path / f).stat().st_size > 100
    eq = {r["planner"]: r for r in out["equal_torque"]["rows"]}
    # PSO over (ε6, t_f) and the 1-D quintic scan agree (ε6 is powerless, see families)
    assert eq["hotp"]["t_f_s"] == pytest.approx(eq["quintic"]["t_f_s"], abs=0.02)


@pytest.mark.parametrize(
    "argv, text",
    [
        (["compare", "--tf", "-1"], "--tf"),
        (["compare", "--start", "5", "--goal", "5"], "differ"),
        (["montecarlo", "--resume"], "--out"),
        (["montecarlo", "--samples", "0"], "samples"),
        (["montecarlo", "--spread", "1.5"], "spread"),
        (["montecarlo", "--plan", "bangbang"], "--plan"),
        (["montecarlo", "--tf", "3"], "--tf"),
    ],
)
def test_cli_bad_input_exit_2(argv, text, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert text in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_cli_out_is_a_file_exit_2(tmp_path, capsys):
    f = tmp_path / "file.txt"
    f.write_text("x")
    for cmd in ("compare", "montecarlo"):
        assert main([cmd, "--out", str(f)]) == 2
        assert "not a directory" in capsys.readouterr().err


@pytest.mark.slow
def test_cli_config_file_sets_plant_and_duration(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[plant]\nK = 150.0\n[trajectory]\ntf = 2.5\n")
    assert main(["compare", "--config", str(cfg), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["t_f_s"] == 2.5 and out["params"]["K"] == 150.0
    rows = {r["planner"]: r for r in out["table"]}
    assert rows["flatness"]["residual_nominal_normalised"] <= 1e-10  # designed for K = 150


@pytest.mark.slow
def test_cli_montecarlo_json(tmp_path, capsys):
    argv = ["montecarlo", "--samples", "4", "--chunk-size", "2", "--dt", "0.002", "--seed",
            "5", "--controller", "fixed-time", "--json", "--out", str(tmp_path),
            "--plan", "robust-9", "--tf", "3", "--motor-command", "eq18"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["seed"] == 5 and out["controllers"] == ["fixed-time"]
    assert out["config"]["command"] == "eq18" and out["reference"]["t_f_s"] == 3.0
    assert out["summary"]["fixed-time"]["residual_rad"]["n_valid"] == 4
    assert (tmp_path / "summary.json").exists() and (tmp_path / "histograms.png").exists()
    text = (tmp_path / "resolved_config.toml").read_text()
    assert "samples = 4" in text and "seed = 5" in text
    assert main(argv + ["--resume"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again == out                      # a resume reports the same result (issue 14)


def test_perturbed_plants_match_the_full_simulate_run():
    """Model mismatch (perturbed plants, nominal controller model): a chunk (one reduced
    simulate call, metrics in the kernel) agrees with the same batch simulated with full
    histories from an explicit x0 (the static link angle of each plant) and reduced by
    simulation.reduce (comb vs direct noise sines: rtol 1e-9)."""
    from flexjoint.simulation import simulate, static_link_angle
    from flexjoint.simulation.reduce import METRICS, Reduce, reduce_result

    cfg = MonteCarloConfig(spread=0.2, **SMALL)
    ref = default_reference()
    inputs = sample_inputs(cfg, P, np.random.default_rng(11), 3)
    plants = [JointParams(**{k: float(inputs[k][i]) for k in ("K", "J_m", "J_l", "Mgl")})
              for i in range(3)]
    x0 = np.zeros((3, 4))
    x0[:, 2] = ref.start
    x0[:, 0] = static_link_angle(ref.start, plants)
    for ctrl in default_controllers().values():
        mine = simulate_perturbed(ctrl, P, ref, cfg, inputs)
        b = simulate(plants, ctrl, ref, x0=x0, t_span=(0.0, cfg.t_end), dt=cfg.dt, model=P,
                     disturbance=[sample_disturbance(cfg, inputs, i) for i in range(3)])
        want = reduce_result(b, Reduce(tol=cfg.tol))
        for k in METRICS:
            np.testing.assert_allclose(mine[k], want[k], rtol=1e-9, atol=1e-15, err_msg=k)
