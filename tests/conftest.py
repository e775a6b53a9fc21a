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
