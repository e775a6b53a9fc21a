"""Compile once, little, visibly: the cold-cache check, the CLI notice, the specialisation
count of the default paths (issue "One door to the kernels", item 5)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import flexjoint as fj
from flexjoint._compiled import cache

SRC = str(Path(fj.__file__).resolve().parents[1])


def _env(cache_dir) -> dict:
    """This process's environment for a child; ``cache_dir`` None: the cache this run uses
    (numba's default beside the sources, or the caller's NUMBA_CACHE_DIR)."""
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = str(cache_dir)
    return env


def _py(code: str, cache_dir, timeout=900) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], env=_env(cache_dir),
                          capture_output=True, text=True, timeout=timeout, check=False)


def test_every_path_names_existing_dispatchers_with_a_compile_estimate():
    from numba.core.registry import CPUDispatcher

    for path, names in cache.PATH_KERNELS.items():
        assert names, path
        for n in names:
            assert isinstance(cache._dispatcher(n), CPUDispatcher), (path, n)
            assert cache.COMPILE_CPU_S[n] > 0.0, n
        assert cache.compile_estimate_s(names) > 0.0


def test_fresh_cache_reads_cold_without_compiling(tmp_path):
    # a new NUMBA_CACHE_DIR holds nothing: every kernel of the default paths is cold, and
    # asking compiles nothing (the dispatchers keep no signature)
    names = sorted({n for v in cache.PATH_KERNELS.values() for n in v})
    code = ("import json; from flexjoint._compiled import cache as c; "
            f"names = {names!r}; cold = c.kernels_cold(names); "
            "print(json.dumps([cold, sum(len(c._dispatcher(n).signatures) for n in names), "
            "c.path_cold_estimate('track')]))")
    out = _py(code, tmp_path, timeout=300)
    assert out.returncode == 0, out.stderr
    cold, n_sigs, est = json.loads(out.stdout.strip().splitlines()[-1])
    assert cold == names
    assert n_sigs == 0
    assert est == pytest.approx(cache.compile_estimate_s(cache.PATH_KERNELS["track"]))
    assert not list(tmp_path.rglob("*.nbi"))     # nothing written either


def test_unknown_state_is_none_and_says_nothing(capsys):
    assert cache.kernels_cold(["closed_loop:no_such_kernel"]) is None
    assert cache.kernels_cold(["no_such_module:f"]) is None
    from flexjoint.cli._compile_notice import compile_notice

    cache.PATH_KERNELS["_test_unknown"] = ("closed_loop:no_such_kernel",)
    try:
        assert compile_notice("track", "_test_unknown") == 0.0
    finally:
        del cache.PATH_KERNELS["_test_unknown"]
    assert capsys.readouterr().err == ""


def test_compiled_in_this_process_reads_warm():
    # once a kernel ran in this process it is warm whatever the disk says
    fj.simulate(fj.JointParams.paper(), fj.FiniteTimeNTSMC(),
                fj.HOTP(0.0039761, 0.5, 0.0, 0.1), (0.0, 0.01))
    assert cache.kernels_cold(cache.PATH_KERNELS["simulate"]) == []


def test_simulate_itself_prints_nothing(capfd):
    fj.simulate(fj.JointParams.paper(), fj.FiniteTimeNTSMC(),
                fj.HOTP(0.0039761, 0.5, 0.0, 0.1), (0.0, 0.01))
    out, err = capfd.readouterr()
    assert out == "" and err == ""


_TRACK = [sys.executable, "-m", "flexjoint", "track", "--tf", "0.5", "--duration", "1",
          "--json"]


@pytest.fixture(scope="module")
def module_cache(tmp_path_factory):
    """A NUMBA_CACHE_DIR of its own, created empty: its first use is ``flexjoint track`` on
    that fresh cache (``(folder, completed process)``). Only the fresh-cache check needs it;
    the counts below run on the suite's own cache (a specialisation loaded from a cache
    counts in a dispatcher's ``signatures`` like a compiled one), so they compile nothing
    the rest of the suite does not compile anyway."""
    folder = tmp_path_factory.mktemp("numba_cache")
    assert not any(folder.iterdir())
    first = subprocess.run(_TRACK, env=_env(folder), capture_output=True, text=True,
                           timeout=900, check=False)
    return folder, first


@pytest.mark.slow
def test_track_says_compiling_once_on_a_fresh_cache(module_cache):
    folder, first = module_cache       # the first run on an empty cache folder
    assert first.returncode == 0, first.stderr
    assert first.stderr.count("compiling kernels (first use on this machine, about ") == 1
    assert list(folder.rglob("*.nbi"))          # the kernels are now cached
    second = subprocess.run(_TRACK, env=_env(folder), capture_output=True, text=True,
                            timeout=900, check=False)
    assert second.returncode == 0, second.stderr
    assert "compiling kernels" not in second.stderr
    assert json.loads(second.stdout) == json.loads(first.stdout)   # same run, same numbers


#: the default single-joint paths, run in one fresh process (the count is the same on a cold
#: or a warm cache: numba adds a specialisation it loads from the cache to ``signatures``
#: exactly as one it compiles)
_DEFAULT_PATHS = r"""
import contextlib, io, json
import flexjoint as fj
from flexjoint.cli import main
from flexjoint._compiled.cache import dispatchers
P, R = fj.JointParams.paper(), fj.HOTP(0.0039761, 2.928, 0.1745, 0.7854)
import warnings
warnings.simplefilter("ignore")
fj.simulate(P, fj.FixedTimeNTSMC(), R, (0.0, 4.0))
fj.simulate(P, fj.FiniteTimeNTSMC(), R, (0.0, 4.0))
with contextlib.redirect_stdout(io.StringIO()):
    assert main(['track', '--duration', '4', '--json']) == 0
    assert main(['montecarlo', '--samples', '4', '--chunk-size', '4', '--json']) == 0
single = {n: len(d.signatures) for n, d in dispatchers().items() if d.signatures}
with contextlib.redirect_stdout(io.StringIO()):
    assert main(['arm', 'track', '--goal', '60', '-30', '--tf', '0.5', '--duration', '1',
                 '--json']) == 0
every = {n: len(d.signatures) for n, d in dispatchers().items() if d.signatures}
print(json.dumps([single, every]))
"""

#: at most this many compiled specialisations for the default single-joint paths (measured
#: 11: 5 for simulate/track, 6 more for montecarlo's sampled study kernel (the 2 kHz default
#: through simulate(..., reduce=...)): the batch, its block and the four small helpers LLVM
#: inlines (lanes._LLVM_INLINED: compiled as their own functions they cost less numba front
#: end than inlined in numba's IR); 16 while the study integrated the continuous loop
#: (DOP853 + RK4 study kernels), 20 before the law and segment switches became runtime
#: values; see benchmarks/compile_cost.py)
MAX_SINGLE_JOINT_SPECIALISATIONS = 11


@pytest.mark.slow
def test_default_paths_compile_few_specialisations():
    # on the suite's own cache: the count does not depend on what the cache holds, and the
    # kernels it compiles (if cold) are the ones the other tests load
    out = _py(_DEFAULT_PATHS, None, timeout=1500)
    assert out.returncode == 0, out.stderr[-2000:]
    single, every = json.loads(out.stdout.strip().splitlines()[-1])
    assert sum(single.values()) <= MAX_SINGLE_JOINT_SPECIALISATIONS, single
    # the big kernels once each: no literal switch forces a second copy of an integrator
    for k in ("closed_loop:rk4_zoh_integrate", "lanes:study_zoh_batch_lanes"):
        assert single.get(k) == 1, (k, single)
    # no dispatcher twice: a literal or an omitted argument would force a second copy
    assert max(every.values()) == 1, {k: v for k, v in every.items() if v > 1}
    for k in ("closed_loop:_dop853_core", "study_kernels:study_rk4",
              "study_kernels:study_zoh"):   # not on these paths
        assert single.get(k, 0) <= 1, (k, single)
    assert sum(every.values()) - sum(single.values()) <= 15, every


_WARM_PATH = r"""
import contextlib, io, json, sys
from flexjoint.cli import main
from flexjoint._compiled.cache import dispatchers
with contextlib.redirect_stdout(io.StringIO()):
    assert main(json.loads(sys.argv[1])) == 0
print(json.dumps(sorted(n for n, d in dispatchers().items() if d.signatures)))
"""


@pytest.mark.slow
@pytest.mark.parametrize("path, argv", [
    ("track", ["track", "--tf", "0.5", "--duration", "1", "--json"]),
    ("montecarlo", ["montecarlo", "--samples", "4", "--chunk-size", "4", "--json"]),
])
def test_path_kernels_are_what_a_warm_run_loads(path, argv):
    # a warm run loads exactly its entry kernels from the cache (their callees are linked
    # into them): PATH_KERNELS must name them, or the notice would miss a cold compile.
    # The suite's cache may already hold this path's kernels (then both runs are warm);
    # the second run is a warm run whatever it held before.
    for _ in range(2):      # (cold: compiles and caches), then warm
        out = subprocess.run([sys.executable, "-c", _WARM_PATH, json.dumps(argv)],
                             env=_env(None), capture_output=True, text=True,
                             timeout=1500, check=False)
        assert out.returncode == 0, out.stderr[-2000:]
    loaded = json.loads(out.stdout.strip().splitlines()[-1])
    assert loaded and set(loaded) <= set(cache.PATH_KERNELS[path]), loaded
