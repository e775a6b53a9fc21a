"""The documentation site builds with warnings as errors, with an API page per public name.

Runs ``python -m sphinx -W -b html`` on a copy of ``docs/`` and ``examples/gallery/`` in a
temporary directory (the gallery writes generated sources next to ``conf.py``, so the
checkout stays untouched), executing the gallery examples.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import types
from pathlib import Path

import pytest

import flexjoint

pytestmark = pytest.mark.slow  # slow tier (README, Run the tests)

ROOT = Path(__file__).resolve().parents[1]
for _mod in ("sphinx", "numpydoc", "myst_parser", "sphinx_gallery", "pydata_sphinx_theme"):
    pytest.importorskip(_mod, reason='the docs extra is needed: pip install -e ".[docs]"')

GENERATED = ("_build", "api", "auto_examples", "commands", "sg_execution_times.rst",
             "__pycache__")
#: public names without an API page (the version string; the errors module, whose classes
#: have pages)
HIDDEN = ("__version__", "errors")
#: the API index's groups, in order (by layer; the arm names together)
LAYERS = ("Models", "Trajectories", "Controllers", "Simulation", "Analysis", "Optimisation",
          "Studies", "Multi-link arms", "Errors and warnings")


@pytest.fixture(scope="module")
def built_site(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("docs-build")
    shutil.copytree(ROOT / "docs", tmp / "docs", ignore=shutil.ignore_patterns(*GENERATED))
    shutil.copytree(ROOT / "examples" / "gallery", tmp / "examples" / "gallery",
                    ignore=shutil.ignore_patterns("__pycache__"))
    out = tmp / "html"
    env = dict(os.environ, MPLBACKEND="Agg",
               PYTHONPATH=os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
         str(tmp / "docs"), str(out)],
        capture_output=True, text=True, env=env, timeout=900,
    )
    assert proc.returncode == 0, f"sphinx failed:\n{proc.stdout[-4000:]}\n{proc.stderr[-8000:]}"
    assert "WARNING" not in proc.stderr and "ERROR" not in proc.stderr, proc.stderr[-8000:]
    return out


@pytest.mark.slow
def test_every_public_name_has_an_api_page(built_site):
    index = (built_site / "api" / "index.html").read_text(encoding="utf-8")
    for name in HIDDEN:
        assert f"generated/flexjoint.{name}.html" not in index, f"{name} is listed"
    headings = re.findall(r"<h2>(.*?)<a", index)
    positions = [next((i for i, h in enumerate(headings) if h.startswith(layer)), None)
                 for layer in LAYERS]
    assert None not in positions and positions == sorted(positions), headings
    arms_section = index.split("<h2>Multi-link arms", 1)[1]
    for name in ("ElasticJointArm", "joint_plan", "plan_flatness"):
        assert f"generated/flexjoint.{name}.html" in arms_section, name
    for name in (n for n in flexjoint.__all__ if n not in HIDDEN):
        page = built_site / "api" / "generated" / f"flexjoint.{name}.html"
        assert page.is_file(), f"no API page for flexjoint.{name}"
        html = page.read_text(encoding="utf-8")
        obj = getattr(flexjoint, name)
        anchor = (f"module-{obj.__name__}" if isinstance(obj, types.ModuleType)
                  else f"flexjoint.{name}")
        assert f'id="{anchor}"' in html, f"flexjoint.{name}: no object description on its page"
        assert f"generated/flexjoint.{name}.html" in index, f"{name} missing from api/index"
    # documented, not empty: numpydoc rendered a parameter list for a function and a class
    for name in ("simulate", "ei_shaper", "JointParams"):
        html = (built_site / "api" / "generated" / f"flexjoint.{name}.html").read_text("utf-8")
        assert "Parameters" in html or "Attributes" in html, name
    # the numpydoc sections of the plan most users start with, with units
    html = (built_site / "api" / "generated" / "flexjoint.HOTP.html").read_text("utf-8")
    for section in ("Parameters", "Raises", "Examples", "[rad]", "[s]"):
        assert section in html, f"flexjoint.HOTP page lacks {section!r}"


@pytest.mark.slow
def test_command_gallery_shows_every_command_with_its_output(built_site):
    """The command gallery ran every command at build time (a failing command fails the
    build) and shows its command line, its output and, where it writes one, its figure."""
    sys.path.insert(0, str(ROOT / "docs"))
    try:
        from _commands import COMMANDS
    finally:
        sys.path.remove(str(ROOT / "docs"))
    html = (built_site / "commands" / "index.html").read_text(encoding="utf-8")
    for name, _what, _argv, figure, _caption in COMMANDS:
        assert f'section id="flexjoint-{name.replace(" ", "-")}"' in html, name
        if figure:
            png = name.replace(" ", "-") + ".png"
            assert png in html and (built_site / "_images" / png).is_file(), png
    assert "optimum   : eps6" in html       # what `flexjoint optimize` printed


@pytest.mark.slow
def test_markdown_pages_and_gallery_are_built(built_site):
    for page in ("index", "beyond", "paper-errata", "performance", "config"):
        html = (built_site / f"{page}.html").read_text(encoding="utf-8")
        # a Markdown table that did not parse (e.g. a bare | inside a cell) becomes a paragraph
        broken = re.findall(r"\|\s*(?:-{3,}|—|–)\s*\|", html)
        assert not broken, f"{page}: unparsed Markdown table: {broken[:2]}"
    examples = sorted(p.stem for p in (ROOT / "examples" / "gallery").glob("plot_*.py"))
    assert len(examples) >= 3
    for ex in examples:
        html = (built_site / "auto_examples" / f"{ex}.html").read_text(encoding="utf-8")
        figures = re.findall(rf'src="[^"]*sphx_glr_{ex}_\d+\.png"', html)
        assert figures, f"{ex}: no figure was produced when the example ran"
        for src in figures:
            rel = src.split('"')[1]
            assert (built_site / "auto_examples" / rel).is_file(), rel
