import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

# Two tiers (README, "Run the tests"): ``pytest -q`` runs everything (CI); ``pytest -m "not
# slow"`` the fast tier for development; both in two xdist workers (pyproject addopts). The
# marker must keep meaning something: a full-suite run that selects on "slow" and deselects
# nothing is an error, not a silent full run (the workers collect, so the check runs there
# with the same arguments; tests/test_tiers.py runs it both ways).
_DESELECTED: list = []


def pytest_deselected(items):
    _DESELECTED.extend(items)


def pytest_collection_finish(session):
    config = session.config
    expr = config.getoption("markexpr") or ""
    whole_suite = config.args_source is pytest.Config.ArgsSource.TESTPATHS
    if whole_suite and "slow" in expr and not config.getoption("keyword"):
        n_slow = sum(1 for item in _DESELECTED if item.get_closest_marker("slow"))
        n_sel = sum(1 for item in session.items if item.get_closest_marker("slow"))
        if n_slow == 0 and n_sel == 0:
            raise pytest.UsageError(
                f"-m {expr!r} selects on the 'slow' marker but no collected test carries it; "
                "mark the long tests @pytest.mark.slow (tests/conftest.py)")


# The order the two workers take the files in (pyproject: `--dist loadfile
# --no-loadscope-reorder`): the longest first, so that the last file a worker starts is a
# short one and the two finish together (longest-processing-time-first scheduling; xdist's
# own reorder, by number of tests, left the docs build and other long files of few tests to
# the end). Measured seconds per file of a fresh-clone run (setup + call, --durations=0,
# 2026-12-25, a loaded machine: relative); every other file keeps its place after these.
HEAVY_FILES = (
    "test_reproduce.py",                # 486 s
    "test_cli_arm.py",                  # 372
    "test_arm_planners.py",             # 284
    "test_lanes.py",                    # 214
    "test_folders.py",                  # 207
    "test_docs_build.py",               # 171
    "test_fuzz.py",                     # 143
    "test_arms.py",                     # 121
    "test_app_browser.py",              # 86
    "test_export_c.py",                 # 83
    "test_integrity_adversarial.py",    # 80
    "test_report_browser.py",           # 74
    "test_digital.py",                  # 63
    "test_compile_cache.py",            # 63
    "test_kernels.py",                  # 62
    "test_dask.py",                     # 47
    "test_fuzz_batch.py",               # 42
    "test_docstring_examples.py",       # 42
    "test_architecture.py",             # 42
    "test_simulate_plant.py",           # 41
    "test_simulate.py",                 # 40
    "test_cli_adversarial.py",          # 40
)


def pytest_collection_modifyitems(session, config, items):
    rank = {name: i for i, name in enumerate(HEAVY_FILES)}
    # a stable sort: the tests of one file keep their order
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))


@pytest.fixture
def run_cli(capsys):
    """Run the CLI in-process: ``run_cli(*argv) -> (exit code, stdout, stderr)``."""
    from flexjoint.cli import main

    def run(*argv):
        try:
            rc = main(list(argv))
        except SystemExit as exc:
            rc = exc.code
        out, err = capsys.readouterr()
        return rc, out, err

    return run
