"""Fuzzing the command line: random option values never crash the CLI.

Property for every generated ``argv``: the exit code is 0 (then stdout is JSON with finite
numbers only) or 2 (then stderr is exactly one line, no traceback); never 1, never an
exception escaping :func:`flexjoint.cli.main`. Only the cheap commands are fuzzed
(``vibration``, ``optimize`` with a tiny swarm).
"""

from __future__ import annotations

import io
import json
import math
from contextlib import redirect_stderr, redirect_stdout

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import flexjoint.cli as cli

pytestmark = pytest.mark.slow  # slow tier (README, Run the tests)

NUMBER_TEXT = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-10**6, 10**6).map(str),
    st.sampled_from(["nan", "inf", "-inf", "1e400", "-0", "0", "", "abc", "1,5", "0x10",
                     "3.", ".5", "1e-400", "--", "-1"]),
)
#: text that is not an integer (keeps swarm sizes tiny: large ints come only from -3..6)
NOT_AN_INT = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from(["nan", "inf", "", "abc", "1e3", "2.5", "0x10", "--", "1_0"]),
)
SMALL_POS = st.floats(0.05, 8.0).map(lambda v: f"{v:.6g}")


def _finite_json(obj) -> bool:
    if isinstance(obj, float):
        return math.isfinite(obj)
    if isinstance(obj, dict):
        return all(_finite_json(v) for v in obj.values())
    if isinstance(obj, list):
        return all(_finite_json(v) for v in obj)
    return True


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        try:
            rc = cli.main(argv)
        except SystemExit as exc:  # argparse usage errors
            rc = exc.code
    return rc, out.getvalue(), err.getvalue()


def _check(argv):
    rc, out, err = _run(argv)
    assert rc in (0, 2), f"{argv!r} -> exit {rc}: {err!r}"
    assert "Traceback" not in err
    if rc == 2:
        assert len([ln for ln in err.splitlines() if ln.strip()]) == 1, err
        assert out == ""
    else:
        data = json.loads(out)
        assert _finite_json(data), f"non-finite number in {argv!r} output"
    return rc


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(st.sampled_from(["--tf", "--eps6", "--start", "--goal"]),
                       st.one_of(NUMBER_TEXT, SMALL_POS), min_size=1, max_size=4),
       st.sampled_from(["hotp", "quintic", "cubic", "Cubic", "spline", ""]))
def test_vibration_argv_fuzz(opts, trajectory):
    argv = ["vibration", "--json", "--plan", trajectory]
    for k, v in opts.items():
        argv += [f"{k}={v}"]  # '=' keeps values such as '-1' from parsing as options
    _check(argv)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.one_of(st.integers(-3, 6).map(str), NOT_AN_INT),
       st.one_of(st.integers(-3, 4).map(str), NOT_AN_INT),
       st.tuples(st.one_of(NUMBER_TEXT, SMALL_POS), st.one_of(NUMBER_TEXT, SMALL_POS)),
       st.one_of(st.integers(-5, 2**31).map(str), NUMBER_TEXT))
def test_optimize_argv_fuzz(particles, iterations, tf_bounds, seed):
    argv = ["optimize", "--json", f"--particles={particles}", f"--iterations={iterations}",
            f"--seed={seed}", "--tf-bounds", *(f"{v}" for v in tf_bounds)]
    if any(v.startswith("-") for v in tf_bounds):  # nargs=2 cannot take '-x' tokens
        argv = argv[:-3]
    rc = _check(argv)
    if rc == 0:
        assert int(particles) >= 1 and int(iterations) >= 1
