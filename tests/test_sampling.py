"""The one parameter sampler (flexjoint.studies.sampling): distributions, not only ranges."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

import flexjoint as fj
from flexjoint import InvalidParameterError
from flexjoint.studies.montecarlo import MonteCarloConfig, sample_inputs
from flexjoint.studies.sampling import (
    LogUniform,
    Normal,
    Uniform,
    draw,
    parse_distribution,
    relative,
    sample_parameters,
)

N = 200_000


def _ks(x, cdf):
    return stats.kstest(x, cdf).pvalue


def test_uniform_column_is_generator_uniform_bit_for_bit():
    a = draw({"x": Uniform(-2.0, 3.0), "y": Uniform(6.0, 10.0)}, np.random.default_rng(5), 1000)
    ref = np.random.default_rng(5).uniform([-2.0, 6.0], [3.0, 10.0], size=(1000, 2))
    assert a["x"].tobytes() == ref[:, 0].tobytes() and a["y"].tobytes() == ref[:, 1].tobytes()


def test_uniform_distribution_both_signs_mean_spread():
    x = draw({"x": Uniform(-1.0, 1.0)}, np.random.default_rng(0), N)["x"]
    assert (x < 0).mean() == pytest.approx(0.5, abs=0.005)          # both signs, balanced
    assert x.mean() == pytest.approx(0.0, abs=4 * (1 / math.sqrt(3)) / math.sqrt(N))
    assert x.std() == pytest.approx(Uniform(-1, 1).std, rel=0.01)
    assert -1.0 <= x.min() and x.max() < 1.0
    assert _ks(x, stats.uniform(-1, 2).cdf) > 1e-3


def test_truncated_normal_mean_spread_support_and_shape():
    d = Normal(1.0, 0.1, 3.0)
    x = draw({"f": d}, np.random.default_rng(1), N)["f"]
    assert x.mean() == pytest.approx(1.0, abs=4 * 0.1 / math.sqrt(N))
    # sd of a normal truncated at ±3σ: 0.9866 σ (not σ, and not the clipped value)
    assert d.std == pytest.approx(0.1 * 0.98658, rel=1e-4)
    assert x.std() == pytest.approx(d.std, rel=0.01)
    assert x.min() >= 0.7 and x.max() <= 1.3
    assert (x < 1.0).mean() == pytest.approx(0.5, abs=0.005)
    # truncated, not clipped: the outer band 2.9σ..3σ holds the truncated density's share
    # (clipping at ±3σ would add 0.27 % of the samples there)
    share = 2 * (stats.norm.cdf(3) - stats.norm.cdf(2.9)) / (2 * stats.norm.cdf(3) - 1)
    band = np.count_nonzero(np.abs(x - 1.0) > 0.29)
    assert abs(band - share * N) < 5 * math.sqrt(share * N)
    assert _ks(x, stats.truncnorm(-3, 3, loc=1.0, scale=0.1).cdf) > 1e-3


def test_loguniform_is_uniform_in_log():
    x = draw({"k": LogUniform(1e-2, 1e2)}, np.random.default_rng(2), N)["k"]
    lx = np.log10(x)
    assert lx.mean() == pytest.approx(0.0, abs=0.02)
    assert lx.std() == pytest.approx(4 / math.sqrt(12), rel=0.01)
    assert x.min() >= 1e-2 and x.max() <= 1e2


def test_columns_are_independent_of_each_other():
    x = draw({"a": Uniform(0, 1), "b": Normal(0, 1)}, np.random.default_rng(3), N)
    assert abs(np.corrcoef(x["a"], x["b"])[0, 1]) < 0.01


@pytest.mark.parametrize("dist", ["uniform", "normal"])
def test_montecarlo_inputs_spread_around_nominal(dist):
    cfg = MonteCarloConfig(spread=0.2, distribution=dist, n_samples=10)
    p = fj.JointParams.paper()
    x = sample_inputs(cfg, p, np.random.default_rng(4), 50_000)
    sd = 0.2 / math.sqrt(3) if dist == "uniform" else relative(0.2, "normal").std
    for name in ("K", "J_m", "J_l", "Mgl"):
        nom = getattr(p, name)
        f = x[name] / nom
        assert f.mean() == pytest.approx(1.0, abs=5 * sd / math.sqrt(f.size)), name
        assert f.std() == pytest.approx(sd, rel=0.02), name
        assert (f < 1).mean() == pytest.approx(0.5, abs=0.01), name      # both sides
        assert f.min() >= 0.7 and f.max() <= 1.3
    # disturbance step of random sign, uniform size
    s = x["step_amplitude_Nm"]
    assert (s < 0).mean() == pytest.approx(0.5, abs=0.01)
    assert s.std() == pytest.approx(cfg.step_amplitude / math.sqrt(3), rel=0.02)
    assert x["noise_phases_rad"].shape == (50_000, cfg.noise_components)
    # parameters are mutually independent
    assert abs(np.corrcoef(x["K"], x["J_l"])[0, 1]) < 0.03


def test_montecarlo_unperturbed_parameters_stay_nominal():
    cfg = MonteCarloConfig(perturb=("K",), n_samples=10)
    x = sample_inputs(cfg, fj.JointParams.paper(), np.random.default_rng(0), 100)
    assert np.all(x["J_l"] == 8.0) and np.unique(x["K"]).size == 100


def test_sample_parameters_is_the_one_sampler_and_keeps_its_stream():
    from flexjoint import simulation
    from flexjoint.studies import sampling

    assert fj.sample_parameters is sample_parameters
    assert not hasattr(simulation, "sample_parameters")   # one home, below no upward import
    assert isinstance(fj.sample_parameters(2, rng=0), sampling.ParameterSample)
    s = fj.sample_parameters(300, spread=0.3, rng=9)
    gen = np.random.default_rng(9)
    u = gen.uniform(0.7, 1.3, size=(300, 4))
    nom = np.array([120.0, 10.0, 8.0, 10.0])
    got = np.array([[p.K, p.J_m, p.J_l, p.Mgl] for p in s.params])
    assert got.tobytes() == (u * nom).tobytes()
    assert s.e1_0.tobytes() == gen.uniform(0.0, math.radians(15), 300).tobytes()


@pytest.mark.parametrize(("text", "needle"), [
    ("cauchy:0:1", "unknown distribution"), ("uniform:1", "takes 2"),
    ("uniform:2:1", "LO <= HI"), ("normal:0:-1", "SD must be >= 0"),
    ("loguniform:0:1", "loguniform LO"), ("uniform:a:1", "not a number"),
    ("uniform:0:inf", "not finite"),
])
def test_parse_distribution_errors(text, needle):
    with pytest.raises(InvalidParameterError, match=needle):
        parse_distribution(text)


def test_parse_distribution_round_trip():
    for d in (Uniform(6, 10), Normal(120, 5, 2.5), LogUniform(0.1, 10)):
        assert parse_distribution(d.spec()) == d
