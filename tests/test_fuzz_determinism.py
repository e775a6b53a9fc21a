"""Determinism: same inputs and seed -> bit-identical results; different seeds -> different
PSO paths; no global random state anywhere (static audit + runtime check)."""

from __future__ import annotations

import json
import random
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

import flexjoint as fj
import flexjoint.cli as cli

pytestmark = pytest.mark.slow  # slow tier (README, Run the tests)

SRC = Path(fj.__file__).resolve().parent

#: legacy/global RNG entry points that must never appear in the package
GLOBAL_RNG = re.compile(
    r"np\.random\.(seed|rand|randn|randint|random_sample|random|uniform|normal|choice|"
    r"shuffle|permutation|RandomState|get_state|set_state)\s*\(|"
    r"^\s*import random\b|^\s*from random import|\brandom\.(random|seed|uniform|randint|"
    r"choice|gauss|shuffle|sample)\s*\(|default_rng\(\s*\)",
    re.MULTILINE,
)


def test_no_global_rng_in_the_package():
    offenders = []
    for path in sorted(SRC.rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        for m in GLOBAL_RNG.finditer(text):
            line = text.count("\n", 0, m.start()) + 1
            offenders.append(f"{path.relative_to(SRC.parent)}:{line}: {m.group(0).strip()}")
    assert offenders == [], "global RNG use:\n" + "\n".join(offenders)


def test_audit_regex_catches_offenders():
    for bad in ["np.random.seed(0)", "x = np.random.rand(3)", "import random",
                "random.random()", "rng = np.random.default_rng()",
                "np.random.normal(size=3)"]:
        assert GLOBAL_RNG.search(bad), bad
    for ok in ["np.random.default_rng(seed)", "np.random.SeedSequence(seed)",
               "gen.random((n, d))", "rng.normal(size=3)"]:
        assert not GLOBAL_RNG.search(ok), ok


def _sphere(x):
    return np.sum((x - 0.3) ** 2, axis=1)


@pytest.fixture
def restore_global_rng():
    """These tests touch the legacy global state on purpose (to watch it); restore it."""
    np_state, py_state = np.random.get_state(), random.getstate()  # noqa: NPY002
    yield
    np.random.set_state(np_state)  # noqa: NPY002
    random.setstate(py_state)


def test_library_leaves_global_random_state_untouched(restore_global_rng):
    np.random.seed(12345)  # noqa: NPY002 - the test sets the legacy state to watch it
    random.seed(12345)
    np_before, py_before = np.random.get_state(), random.getstate()  # noqa: NPY002
    fj.pso(_sphere, [(0.0, 1.0), (-1.0, 1.0)], n_particles=8, iterations=5, rng=3)
    fj.optimize_hotp(fj.JointParams.paper(), n_particles=8, iterations=3, rng=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", fj.DoubtfulSettingWarning)
        fj.simulate(fj.JointParams.paper(), fj.FixedTimeNTSMC(), fj.HOTP(0.0, 1.0),
                    t_span=(0.0, 0.05), dt=0.01)
    np_after = np.random.get_state()  # noqa: NPY002
    assert np_before[0] == np_after[0] and np.array_equal(np_before[1], np_after[1])
    assert np_before[2:] == np_after[2:]
    assert random.getstate() == py_before


def test_pso_same_seed_bit_identical_and_independent_of_global_state(restore_global_rng):
    kw = {"n_particles": 10, "iterations": 8, "record_positions": True}
    a = fj.pso(_sphere, [(0.0, 1.0), (-1.0, 1.0)], rng=7, **kw)
    np.random.seed(999)  # noqa: NPY002 - perturbing the global RNG must not matter
    b = fj.pso(_sphere, [(0.0, 1.0), (-1.0, 1.0)], rng=7, **kw)
    assert a.positions.tobytes() == b.positions.tobytes()
    assert a.history.tobytes() == b.history.tobytes()
    assert json.dumps(a.to_dict(), sort_keys=True) == json.dumps(b.to_dict(), sort_keys=True)
    assert a.seed == 7


def test_pso_different_seeds_take_different_paths():
    kw = {"n_particles": 10, "iterations": 8, "record_positions": True}
    paths = [fj.pso(_sphere, [(0.0, 1.0), (-1.0, 1.0)], rng=s, **kw).positions
             for s in range(5)]
    for i in range(5):
        for j in range(i + 1, 5):
            assert not np.array_equal(paths[i], paths[j]), (i, j)
            # already the initial swarms differ
            assert not np.array_equal(paths[i][0], paths[j][0]), (i, j)


def test_pso_seed_none_records_a_replayable_seed():
    a = fj.pso(_sphere, [(0.0, 1.0)], n_particles=5, iterations=4, rng=None)
    assert isinstance(a.seed, int)
    b = fj.pso(_sphere, [(0.0, 1.0)], n_particles=5, iterations=4, rng=a.seed)
    assert a.history.tobytes() == b.history.tobytes()


def test_optimize_hotp_bit_identical():
    p = fj.JointParams.paper()
    a = fj.optimize_hotp(p, n_particles=12, iterations=6, rng=4).to_dict()
    b = fj.optimize_hotp(p, n_particles=12, iterations=6, rng=4).to_dict()
    c = fj.optimize_hotp(p, n_particles=12, iterations=6, rng=5).to_dict()
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)
    assert json.dumps(a, sort_keys=True) != json.dumps(c, sort_keys=True)


@pytest.mark.parametrize("ctrl", [fj.FiniteTimeNTSMC, fj.FixedTimeNTSMC])
def test_simulation_bit_identical(ctrl):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", fj.DoubtfulSettingWarning)
        runs = [fj.simulate(fj.JointParams.paper(), ctrl(),
                            fj.HOTP(4.2146e-3, 2.928, np.radians(5), np.radians(45)),
                            t_span=(0.0, 0.5), dt=1e-3) for _ in range(2)]
    a, b = runs
    for name in ("t", "x", "u", "s", "e1", "e2", "E", "tau"):
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name
    da = json.dumps(a.to_dict(arrays=False), sort_keys=True, default=str)
    db = json.dumps(b.to_dict(arrays=False), sort_keys=True, default=str)
    assert da == db  # metadata carries no timestamps or wall-clock times


def test_band_limited_disturbance_seeded():
    d1 = fj.Disturbance.band_limited(0.5, 1.0, 5.0, rng=3)
    d2 = fj.Disturbance.band_limited(0.5, 1.0, 5.0, rng=3)
    d3 = fj.Disturbance.band_limited(0.5, 1.0, 5.0, rng=4)
    t = np.linspace(0.0, 2.0, 101)
    assert d1(t).tobytes() == d2(t).tobytes()
    assert not np.array_equal(d1(t), d3(t))


@pytest.mark.parametrize("argv", [
    ["optimize", "--json", "--particles", "8", "--iterations", "5", "--seed", "3"],
    ["vibration", "--json", "--tf", "2.928"],
])
def test_cli_json_output_bit_identical(argv, capsys):
    outs = []
    for _ in range(2):
        assert cli.main(argv) == 0
        outs.append(capsys.readouterr().out)
    assert outs[0] == outs[1] and outs[0].strip().startswith("{")


def test_cli_optimize_different_seeds_differ(capsys):
    base = ["optimize", "--json", "--particles", "8", "--iterations", "5", "--seed"]
    res = []
    for seed in ("1", "2"):
        assert cli.main(base + [seed]) == 0
        res.append(json.loads(capsys.readouterr().out))
    assert res[0] != res[1]


# ---------------------------------------------------------------- figures and reports
def _figure():
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0.0, 1.0, 2.0], [0.0, 1.0, 0.5], label="x")
    ax.legend()
    ax.set_xlabel("time t [s]")
    return fig


@pytest.mark.parametrize("fmt", ["png", "svg", "pdf"])
def test_report_figures_bit_identical(fmt):
    """No creation date (svg/pdf metadata) and no random element ids (svg.hashsalt)."""
    import matplotlib.pyplot as plt

    from flexjoint.presentation.plotting.paper import figure_bytes

    blobs = []
    for _ in range(2):
        fig = _figure()
        blobs.append(figure_bytes(fig, fmt))
        plt.close(fig)
    assert blobs[0] == blobs[1]


@pytest.mark.parametrize("fmt", ["svg", "pdf", "png"])
def test_beyond_figures_bit_identical(fmt, tmp_path):
    from flexjoint.presentation.plotting.beyond import save_figure

    for name in ("a", "b"):
        save_figure(_figure(), tmp_path / f"{name}.{fmt}")
    assert (tmp_path / f"a.{fmt}").read_bytes() == (tmp_path / f"b.{fmt}").read_bytes()


@pytest.mark.parametrize("fmt", ["svg", "pdf"])
def test_track_plot_bit_identical(fmt, tmp_path, capsys):
    argv = ["track", "--tf", "0.5", "--duration", "0.6", "--dt", "0.01", "--json"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", fj.DoubtfulSettingWarning)
        for name in ("a", "b"):
            assert cli.main(argv + ["--plot", str(tmp_path / f"{name}.{fmt}")]) == 0
    capsys.readouterr()
    assert (tmp_path / f"a.{fmt}").read_bytes() == (tmp_path / f"b.{fmt}").read_bytes()


@pytest.mark.parametrize("suffix", ["npz", "json"])
def test_saved_time_histories_bit_identical(suffix, tmp_path, capsys):
    argv = ["track", "--tf", "0.5", "--duration", "0.6", "--dt", "0.01", "--json"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", fj.DoubtfulSettingWarning)
        for name in ("a", "b"):
            assert cli.main(argv + ["--save", str(tmp_path / name / f"run.{suffix}")]) == 0
    capsys.readouterr()
    for f in (f"run.{suffix}", "resolved_config.toml"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f
