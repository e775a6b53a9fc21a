"""The two test tiers (README, "Run the tests"): ``pytest -m "not slow"`` must leave something
out, and the guard in ``tests/conftest.py`` must notice when it would not (issue 22, item 6)."""

from __future__ import annotations

import ast
import shlex
import tomllib
from pathlib import Path

import pytest

pytest_plugins = ["pytester"]

TESTS = Path(__file__).parent
#: whole files that belong to the slow tier (browser, Dask cluster, docs build, fuzzing)
SLOW_FILES = {"test_app_browser.py", "test_report_browser.py", "test_dask.py",
              "test_docs_build.py"}


def _marks_slow(node) -> bool:
    text = ast.unparse(node)
    return "mark.slow" in text


def _slow_marked():
    """``{file: [marked function or "<module>"]}`` read from the test sources."""
    out: dict[str, list[str]] = {}
    for path in sorted(TESTS.glob("test_*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in tree.body:
            if isinstance(node, ast.Assign) and any(
                    getattr(t, "id", "") == "pytestmark" for t in node.targets) and _marks_slow(
                    node.value):
                out.setdefault(path.name, []).append("<module>")
            elif isinstance(node, (ast.FunctionDef, ast.ClassDef)) and any(
                    _marks_slow(d) for d in node.decorator_list):
                out.setdefault(path.name, []).append(node.name)
    return out


def test_the_slow_tier_holds_the_long_files_and_more():
    marked = _slow_marked()
    whole = {f for f, names in marked.items() if "<module>" in names}
    assert SLOW_FILES <= whole, f"mark these files slow (pytestmark): {SLOW_FILES - whole}"
    assert sum(len(v) for v in marked.values()) > len(SLOW_FILES)


#: inner runs without the heavy third-party plugins (the hook under test is conftest's)
LIGHT = ("-p", "no:hypothesispytest", "-p", "no:benchmark", "-p", "no:cacheprovider")


def _suite(pytester, body: str):
    conftest = (TESTS / "conftest.py").read_text(encoding="utf-8")
    pytester.makeconftest(conftest)
    pytester.makeini("[pytest]\ntestpaths = tests\naddopts = --strict-markers\n"
                     "markers =\n    slow: long\n")
    (pytester.path / "tests").mkdir(exist_ok=True)
    (pytester.path / "tests" / "test_a.py").write_text(body, encoding="utf-8")


def test_a_slow_selection_that_deselects_nothing_is_an_error(pytester):
    _suite(pytester, "def test_fast():\n    pass\n")
    r = pytester.runpytest_inprocess(*LIGHT, "-m", "not slow")
    assert r.ret == pytest.ExitCode.USAGE_ERROR
    r.stderr.fnmatch_lines(["*no collected test carries it*"])
    # naming files explicitly is a targeted run: no check
    r = pytester.runpytest_inprocess(*LIGHT, "-m", "not slow", "tests/test_a.py")
    assert r.ret == 0


def test_a_slow_selection_that_deselects_runs(pytester):
    _suite(pytester, "import pytest\n\ndef test_fast():\n    pass\n\n"
                     "@pytest.mark.slow\ndef test_long():\n    pass\n")
    r = pytester.runpytest_inprocess(*LIGHT, "-m", "not slow")
    assert r.ret == 0
    r.assert_outcomes(passed=1, deselected=1)
    r = pytester.runpytest_inprocess(*LIGHT)
    r.assert_outcomes(passed=2)


def test_a_misspelt_marker_fails_collection(pytester):
    _suite(pytester, "import pytest\n\n@pytest.mark.slwo\ndef test_long():\n    pass\n")
    r = pytester.runpytest_inprocess(*LIGHT)
    assert r.ret == pytest.ExitCode.INTERRUPTED
    r.stdout.fnmatch_lines(["*slwo*"])   # unknown mark: an error, not a silent no-op


def _pyproject() -> dict:
    return tomllib.loads((TESTS.parent / "pyproject.toml").read_text(encoding="utf-8"))


def test_the_readme_command_runs_in_two_workers_a_file_per_worker():
    # `pytest -q` (README, CI) distributes over two processes; whole files go to one worker so
    # a module's fixtures (the docs build, the fresh-cache folder) are built once
    project = _pyproject()
    addopts = shlex.split(project["tool"]["pytest"]["ini_options"]["addopts"])
    assert addopts[addopts.index("-n") + 1] == "2", addopts
    assert addopts[addopts.index("--dist") + 1] == "loadfile", addopts
    # the files go out in conftest's order (the longest first), every listed file exists
    assert "--no-loadscope-reorder" in addopts, addopts
    from conftest import HEAVY_FILES

    assert all((TESTS / name).is_file() for name in HEAVY_FILES)
    assert len(set(HEAVY_FILES)) == len(HEAVY_FILES)
    assert any(r.replace(" ", "").startswith("pytest-xdist")
               for r in project["project"]["optional-dependencies"]["test"])


@pytest.mark.slow
def test_the_guard_holds_in_worker_processes(pytester):
    # under xdist the workers collect (one is enough): the same usage error and selection
    pytest.importorskip("xdist")
    _suite(pytester, "def test_fast():\n    pass\n")
    r = pytester.runpytest_subprocess(*LIGHT, "-n", "1", "-m", "not slow")
    assert r.ret == pytest.ExitCode.USAGE_ERROR
    r.stderr.fnmatch_lines(["*no collected test carries it*"])
    _suite(pytester, "import pytest\n\ndef test_fast():\n    pass\n\n"
                     "@pytest.mark.slow\ndef test_long():\n    pass\n")
    r = pytester.runpytest_subprocess(*LIGHT, "-n", "1", "-m", "not slow")
    r.assert_outcomes(passed=1)
    r = pytester.runpytest_subprocess(*LIGHT, "-n", "1")
    r.assert_outcomes(passed=2)
