"""The Examples sections of the API reference run, and print what they claim.

Every public name of :mod:`flexjoint` (``flexjoint.__all__``: functions, classes with their
methods, the ``metrics`` module) and the helpers documented beside them are searched for
doctests; each docstring with examples is one test (doctest compares the printed output, so
a changed number fails here before a reader sees it on the site).
"""

from __future__ import annotations

import doctest
import inspect
import types

import pytest

import flexjoint
from flexjoint.control.base import phi, tracking_errors
from flexjoint.models.plant import as_plant

_HIDDEN = {"__version__", "errors"}
_EXTRA = {"tracking_errors": tracking_errors, "phi": phi, "as_plant": as_plant}


def _doctests() -> list[doctest.DocTest]:
    finder = doctest.DocTestFinder(recurse=True, exclude_empty=True)
    objects = {n: getattr(flexjoint, n) for n in flexjoint.__all__ if n not in _HIDDEN}
    objects.update(_EXTRA)
    found: dict[str, doctest.DocTest] = {}
    for name, obj in objects.items():
        if not (inspect.isclass(obj) or inspect.isroutine(obj)
                or isinstance(obj, types.ModuleType)):
            continue
        for test in finder.find(obj, f"flexjoint.{name}", module=False, globs={}):
            if test.examples:
                found.setdefault(test.name, test)
    return sorted(found.values(), key=lambda t: t.name)


_TESTS = _doctests()


def test_the_reference_has_examples():
    # the plan, the controller and the simulation a reader starts with carry examples
    names = {t.name for t in _TESTS}
    for name in ("flexjoint.HOTP", "flexjoint.simulate", "flexjoint.FixedTimeNTSMC"):
        assert name in names, f"{name} has no Examples section"
    assert len(_TESTS) >= 40, len(_TESTS)


@pytest.mark.parametrize("test", _TESTS, ids=[t.name for t in _TESTS])
def test_docstring_example(test):
    runner = doctest.DocTestRunner(
        optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    out: list[str] = []
    runner.run(test, out=out.append)
    assert runner.failures == 0, "".join(out)
