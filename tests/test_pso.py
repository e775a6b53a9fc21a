"""Global-best PSO (corrected eq. 57) and the HOTP optimum."""

from __future__ import annotations

import numpy as np
import pytest

from flexjoint import (
    InvalidParameterError,
    InvalidTypeError,
    JointParams,
    PSOResult,
    hotp_residual,
    optimize_hotp,
    pso,
    quintic_zero_times,
)


def sphere(x):
    return np.sum((x - 0.3) ** 2, axis=1)


def rosenbrock(x):
    return 100.0 * (x[:, 1] - x[:, 0] ** 2) ** 2 + (1.0 - x[:, 0]) ** 2


def test_sphere_converges():
    res = pso(sphere, [(-5, 5)] * 3, n_particles=30, iterations=150, rng=1)
    assert isinstance(res, PSOResult)
    np.testing.assert_allclose(res.best_position, 0.3, rtol=0, atol=1e-4)
    assert res.best_cost < 1e-8
    assert res.best_cost == pytest.approx(float(sphere(res.best_position[None])[0]), abs=0)


def test_rosenbrock_converges():
    res = pso(rosenbrock, [(-2, 2), (-1, 3)], n_particles=50, iterations=400, rng=7)
    np.testing.assert_allclose(res.best_position, [1.0, 1.0], rtol=0, atol=1e-3)
    assert res.best_cost < 1e-6


def test_same_seed_identical_different_seed_different():
    a = pso(rosenbrock, [(-2, 2), (-1, 3)], iterations=30, rng=5, record_positions=True)
    b = pso(rosenbrock, [(-2, 2), (-1, 3)], iterations=30, rng=5, record_positions=True)
    c = pso(rosenbrock, [(-2, 2), (-1, 3)], iterations=30, rng=6, record_positions=True)
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.history, b.history)
    assert a.best_cost == b.best_cost and a.seed == b.seed == 5
    assert not np.array_equal(a.positions, c.positions)
    # a Generator works too (seed not known -> None)
    g = pso(rosenbrock, [(-2, 2), (-1, 3)], iterations=30, rng=np.random.default_rng(5))
    np.testing.assert_array_equal(g.history, a.history)
    assert g.seed is None


def test_seed_none_is_recorded_and_reproducible():
    a = pso(sphere, [(-1, 1)] * 2, iterations=10, rng=None)
    assert isinstance(a.seed, int)
    b = pso(sphere, [(-1, 1)] * 2, iterations=10, rng=a.seed)
    np.testing.assert_array_equal(a.history, b.history)


def test_positions_in_bounds_every_iteration_and_velocity_clamped():
    bounds = np.array([(-1.0, 0.5), (2.0, 2.1), (-30.0, 30.0)])

    def edge_seeker(x):  # optimum outside the box pushes particles against the walls
        return -x[:, 0] + x[:, 1] - 0.01 * x[:, 2]

    res = pso(edge_seeker, bounds, n_particles=20, iterations=60, rng=0,
              record_positions=True, v_max_fraction=0.25)
    pos = res.positions
    assert pos.shape == (61, 20, 3)
    assert np.all(pos >= bounds[:, 0]) and np.all(pos <= bounds[:, 1])
    step = np.abs(np.diff(pos, axis=0))
    assert np.all(step <= 0.25 * (bounds[:, 1] - bounds[:, 0]) * (1 + 1e-12))
    np.testing.assert_allclose(res.best_position, [0.5, 2.0, 30.0], rtol=0, atol=1e-12)


def test_history_bookkeeping():
    calls = []

    def f(x):
        calls.append(x.shape)
        return sphere(x)

    res = pso(f, [(-2, 2)] * 2, n_particles=13, iterations=17, rng=3)
    assert calls == [(13, 2)] * 18
    assert res.n_evaluations == 13 * 18
    assert res.history.shape == (18,) and res.best_position_history.shape == (18, 2)
    assert np.all(np.diff(res.history) <= 0)
    assert res.history[-1] == res.best_cost
    np.testing.assert_array_equal(res.best_position_history[-1], res.best_position)
    d = res.to_dict()
    assert d["n_evaluations"] == 234 and d["seed"] == 3 and len(d["history"]) == 18


def test_inertia_schedule_matters():
    # w is used: w = 0 and w = 0.8->0.4 give different trajectories with the same seed
    a = pso(sphere, [(-1, 1)] * 2, iterations=5, rng=2, record_positions=True)
    b = pso(sphere, [(-1, 1)] * 2, iterations=5, rng=2, record_positions=True,
            w_start=0.0, w_end=0.0)
    np.testing.assert_array_equal(a.positions[:2][0], b.positions[:2][0])
    assert not np.array_equal(a.positions[1], b.positions[1])


@pytest.mark.parametrize("kwargs, exc, match", [
    (dict(bounds=[(1.0, -1.0)]), InvalidParameterError, "LO < HI"),
    (dict(bounds=[(0.0, float("nan"))]), InvalidParameterError, "finite"),
    (dict(bounds=[]), InvalidParameterError, "at least one"),
    (dict(bounds=5), InvalidParameterError, "sequence"),
    (dict(bounds=[(0, 1)], n_particles=0), InvalidParameterError, "n_particles"),
    (dict(bounds=[(0, 1)], iterations=0), InvalidParameterError, "iterations"),
    (dict(bounds=[(0, 1)], iterations=2.5), InvalidTypeError, "iterations"),
    (dict(bounds=[(0, 1)], v_max_fraction=0.0), InvalidParameterError, "v_max_fraction"),
    (dict(bounds=[(0, 1)], v_max_fraction=1.5), InvalidParameterError, "v_max_fraction"),
    (dict(bounds=[(0, 1)], c1=-1.0), InvalidParameterError, "c1"),
    (dict(bounds=[(0, 1)], rng="seed"), InvalidTypeError, "rng"),
    (dict(bounds=[(0, 1)], rng=-3), InvalidParameterError, "seed"),
])
def test_bad_inputs_raise(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        pso(sphere, **kwargs)


def test_bad_objectives_raise():
    with pytest.raises(InvalidTypeError, match="callable"):
        pso(None, [(0, 1)])
    with pytest.raises(InvalidParameterError, match="shape"):
        pso(lambda x: x, [(0, 1), (0, 1)])
    with pytest.raises(InvalidParameterError, match="NaN"):
        pso(lambda x: np.full(len(x), np.nan), [(0, 1)])
    # +inf is allowed (infeasible points)
    res = pso(lambda x: np.where(x[:, 0] < 0.5, np.inf, x[:, 0]), [(0, 1)], iterations=40,
              rng=0)
    assert res.best_cost == pytest.approx(0.5, abs=1e-6)


# ----------------------------------------------------------------- HOTP optimum
def test_optimize_hotp_finds_an_exact_zero_of_the_quintic():
    p = JointParams.paper()
    zeros = quintic_zero_times(p.omega, 5.0)
    found = set()
    for seed in range(4):
        opt = optimize_hotp(p, rng=seed)
        assert opt.eps6 == pytest.approx(0.0, abs=1e-6)
        k = int(np.argmin(np.abs(zeros - opt.t_f)))
        assert abs(opt.t_f - zeros[k]) < 1e-5
        assert opt.residual_normalized < 1e-8
        assert opt.residual_normalized == pytest.approx(
            float(hotp_residual(opt.eps6, opt.t_f, p.omega)), abs=1e-15)
        found.add(k)
        d = opt.to_dict()
        assert set(d) >= {"eps6", "tf_s", "residual_amplitude_normalized", "iterations",
                          "evaluations", "seed", "history"}
    # far better than the paper's point (ε6 = 0.0039761, t_f = 2.928 s)
    assert hotp_residual(0.0039761, 2.928, p.omega) > 1e-3 > 1e3 * opt.residual_normalized
    assert found  # which zero depends on the seed; both are global minima


def test_optimize_hotp_respects_custom_bounds():
    opt = optimize_hotp(eps6_bounds=(0.2, 1.0), tf_bounds=(1.0, 2.0), iterations=60, rng=0)
    assert 0.2 <= opt.eps6 <= 1.0 and 1.0 <= opt.t_f <= 2.0
    # on this box the minimum is at the ε6 = 0.2 face (A grows with |ε6|)
    assert opt.eps6 == pytest.approx(0.2, abs=1e-9)


@pytest.mark.parametrize("kwargs, match", [
    (dict(tf_bounds=(0.0, 5.0)), "LO must be > 0"),
    (dict(tf_bounds=(5.0, 1.0)), "LO < HI"),
    (dict(eps6_bounds=(1.0, float("nan"))), "finite"),
])
def test_optimize_hotp_validates(kwargs, match):
    with pytest.raises(InvalidParameterError, match=match):
        optimize_hotp(**kwargs)
    with pytest.raises(InvalidTypeError, match="JointParams"):
        optimize_hotp(params={"K": 1})


@pytest.mark.parametrize("n", [2**40, 10**30])
def test_library_pso_refuses_an_impossible_swarm_before_allocating(n):
    """2^40 or 10^30 particles: one InvalidParameterError naming n_particles and the memory,
    not a MemoryError/OverflowError from numpy."""
    calls = []

    def objective(x):
        calls.append(x.shape)
        return np.zeros(x.shape[0])

    with pytest.raises(InvalidParameterError, match=r"n_particles=\d+.*GiB.*fewer particles"):
        pso(objective, [(0.0, 1.0), (0.0, 1.0)], n_particles=n, iterations=2, rng=0)
    assert calls == []          # refused before the objective ever ran


@pytest.mark.parametrize("backend", ["compiled", "numpy"])
def test_optimize_hotp_refuses_an_impossible_swarm_on_every_backend(backend):
    """The compiled PSO validates its swarm with the same check as the numpy one."""
    with pytest.raises(InvalidParameterError, match=r"n_particles=\d+.*GiB"):
        optimize_hotp(JointParams.paper(), n_particles=2**40, iterations=2, rng=0,
                      backend=backend)
