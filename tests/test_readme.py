"""The README a newcomer reads must stay true: commands, example, CLI reference, links."""

from __future__ import annotations

import argparse
import contextlib
import io
import re
from pathlib import Path

import pytest

from flexjoint.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
INSTALL_AND_REPRODUCE = "python -m pip install -e . && flexjoint reproduce"
INSTALL_AND_TEST = 'python -m pip install -e ".[test]" && python -m pytest -q'


def _code_blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", README, flags=re.S)


def test_fresh_clone_commands_are_verbatim():
    bash = [b.strip() for b in _code_blocks("bash")]
    assert INSTALL_AND_REPRODUCE in bash
    assert INSTALL_AND_TEST in bash


def test_ci_runs_the_readme_test_command_verbatim():
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    commands = [line.strip() for line in ci if line.strip() and not line.startswith("#")]
    assert commands[-1] == INSTALL_AND_TEST


def test_library_example_runs():
    blocks = _code_blocks("python")
    assert blocks, "README needs a python example"
    code = blocks[0]
    assert 8 <= len(code.strip().splitlines()) <= 20
    for step in ("optimize_hotp", "HOTP", "simulate", "metrics"):  # plan, optimise, track
        assert step in code
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        exec(compile(code, "README.md", "exec"), {"__name__": "readme_example"})
    out = buf.getvalue()
    m = re.search(r"e1 < 1e-3 rad after ([0-9.]+) s", out)
    assert m, out
    assert 0.0 < float(m.group(1)) < 6.0  # converged within the simulated horizon


def _registered_commands() -> list[str]:
    parser = build_parser()
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return list(action.choices)
    return []


def test_cli_reference_lists_every_registered_command():
    commands = _registered_commands()
    assert "reproduce" in commands
    ref = README[README.index("## Command-line reference"):]
    for name in commands:
        assert f"`flexjoint {name}" in ref, f"README CLI reference misses {name!r}"


@pytest.mark.parametrize("flag", ["--out", "--format", "--quick", "--quiet", "--seed",
                                  "--link-length", "--no-beyond", "--json", "--config"])
def test_reproduce_options_are_documented_and_exist(flag):
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    options = {o for a in sub.choices["reproduce"]._actions for o in a.option_strings}
    assert flag in options
    assert flag in README


def test_local_links_and_image_exist():
    targets = re.findall(r"\]\(([^)#\s]+)\)", README)
    assert "docs/img/fig11_tracking.png" in targets
    assert (ROOT / "docs" / "img" / "fig11_tracking.png").read_bytes().startswith(b"\x89PNG")
    for doc in ("docs/paper-errata.md", "docs/performance.md", "docs/beyond.md",
                "docs/config.md"):
        assert doc in targets
    # the errata link resolves to the package data file that report.html embeds
    assert (ROOT / "docs" / "paper-errata.md").resolve() == (
        ROOT / "src" / "flexjoint" / "data" / "paper-errata.md").resolve()
    assert "## Performance" in README


def test_cli_reference_names_every_option_of_every_command():
    """The README's CLI reference uses the current option names: every option of every
    command appears in it, and no removed spelling does."""
    import argparse

    import flexjoint.cli as cli

    ref = README[README.index("## Command-line reference"):README.index("## Performance")]
    parser = cli.build_parser()
    subs = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    missing = []
    for name, sub in subs.choices.items():
        for action in sub._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            for flag in action.option_strings:
                if not re.search(re.escape(flag) + r"(?![\w-])", ref):
                    missing.append(f"{name} {flag}")
    assert missing == []
    from flexjoint.vocabulary import FORMER

    for old in FORMER:   # the unreleased package keeps no old spelling
        if old != "--command":   # sweep --command track|arm-track is current
            assert not re.search(re.escape(old) + r"(?![\w-])", ref), old


def test_hero_figure_is_current():
    """Issue 24: the README's (and the docs index's) hero image was a stale picture that
    reproduce no longer made. It is now Fig. 11 as reproduce draws it: the data behind it
    is recomputed here (the full run's tracking scenarios, compiled kernels) and compared
    with the samples committed next to the PNG; on the machine and matplotlib that drew
    it, the PNG must also be byte-identical to a fresh rendering. The fix for a failure:
    ``python -m flexjoint.presentation.hero docs/img``."""
    import hashlib
    import json
    import platform

    import matplotlib
    import numpy as np

    from flexjoint.presentation import hero

    img = ROOT / "docs" / "img"
    meta = json.loads((img / "fig11_tracking.json").read_text(encoding="utf-8"))
    png = (img / "fig11_tracking.png").read_bytes()
    fix = "stale hero figure: run python -m flexjoint.presentation.hero docs/img"
    assert hashlib.sha256(png).hexdigest() == meta["png_sha256"], fix
    fd = hero.hero_figure_data()
    now = hero.data_fingerprint(fd)
    assert set(now) == set(meta["samples"]), fix
    for name, want in meta["samples"].items():
        want = np.asarray(want)
        scale = max(1.0, float(np.max(np.abs(want))))
        np.testing.assert_allclose(now[name], want, rtol=0, atol=1e-6 * scale,
                                   err_msg=f"{name}: {fix}")
    fresh = hero.render(fd)
    if (matplotlib.__version__, platform.machine()) == (meta["matplotlib"], meta["machine"]):
        assert fresh == png, fix
    from PIL import Image

    assert Image.open(io.BytesIO(fresh)).size == Image.open(io.BytesIO(png)).size
    for doc in (README, (ROOT / "docs" / "index.md").read_text(encoding="utf-8")):
        assert "img/fig11_tracking.png" in doc and "presentation.hero" in doc
