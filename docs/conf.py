"""Sphinx configuration of the flexjoint documentation site.

Build with ``python -m sphinx -W -b html docs docs/_build/html`` (warnings are errors).
The API reference is generated at build time from ``flexjoint.__all__`` (one page per public
name, see :func:`write_api_pages`), so names added to the package appear without editing
this directory; the gallery runs ``examples/gallery/plot_*.py`` (sphinx-gallery).
"""

from __future__ import annotations

import inspect
import os
import sys
import types
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
if (ROOT / "src" / "flexjoint").is_dir() and "flexjoint" not in sys.modules:
    # a source checkout: document this tree (an installed flexjoint is used otherwise)
    sys.path.insert(0, str(ROOT / "src"))
os.environ.setdefault("MPLBACKEND", "Agg")

import flexjoint  # noqa: E402

project = "flexjoint"
author = "flexjoint developers"
copyright = "flexjoint developers"  # noqa: A001
release = flexjoint.__version__
version = ".".join(release.split(".")[:2])

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store", "**/*.ipynb_checkpoints",
                    "auto_examples/*.py", "auto_examples/*.ipynb", "auto_examples/*.zip"]
templates_path: list[str] = []

# -- autodoc / numpydoc ---------------------------------------------------------------------
autodoc_default_options = {"member-order": "bysource"}
autodoc_typehints = "none"  # numpydoc's "Parameters" sections carry the types
autosummary_generate = False  # pages are written by write_api_pages below
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# -- MyST (the Markdown pages of docs/) -------------------------------------------------------
myst_enable_extensions = ["dollarmath", "deflist", "colon_fence"]
myst_heading_anchors = 3
# Markdown links to files outside the site (source files, the README, examples/*.toml) are
# repository links, not pages of this site.
suppress_warnings = ["myst.xref_missing"]

# -- HTML -------------------------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = f"flexjoint {release}"
html_theme_options = {
    "navigation_depth": 2,
    "show_toc_level": 2,
    "navbar_align": "left",
    "header_links_before_dropdown": 6,
    "secondary_sidebar_items": ["page-toc"],
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version"],
}
html_static_path = ["_static"]
html_css_files = ["flexjoint.css"]
html_show_sourcelink = False

# -- sphinx-gallery ---------------------------------------------------------------------------
sphinx_gallery_conf = {
    "examples_dirs": str(ROOT / "examples" / "gallery"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "within_subsection_order": "FileNameSortKey",
    "download_all_examples": False,
    "abort_on_example_error": True,
    "only_warn_on_example_error": False,
    "remove_config_comments": True,
    "show_memory": False,
    "image_scrapers": ("matplotlib",),
    "matplotlib_animations": False,
    "reset_modules": ("matplotlib",),
    "min_reported_time": 1,
    "write_computation_times": False,
    "capture_repr": (),
}


# -- API reference generated from flexjoint.__all__ -------------------------------------------
#: the layers of the package, in the order of the reference (DESIGN.md: foundation ->
#: models -> simulation -> analysis/optimize -> studies); multi-link arm names (in models,
#: trajectories, analysis and optimize) have their own group
SECTION_TITLES = {
    "models": "Models: plant parameters and dynamics",
    "trajectories": "Trajectories and input shaping",
    "control": "Controllers",
    "simulation": "Simulation",
    "analysis": "Analysis: residual vibration, robustness, metrics",
    "optimize": "Optimisation: PSO and the HOTP optimum",
    "studies": "Studies: Monte Carlo and sampling",
    "arms": "Multi-link arms",
    "errors": "Errors and warnings",
}
#: not documented as API pages: the version string and the errors module (its classes are)
HIDDEN = {"__version__", "errors"}
#: modules whose public names belong to the arm group (their subpackage otherwise)
_ARM_MODULES = ("models.arm", "models.links", "analysis.modes", "analysis.arm_vibration",
                "trajectories.joint_space", "trajectories.arm_feedforward",
                "optimize.arm_planners", "optimize.arm_problem", "optimize.arm_pso")


def _section(name: str, obj) -> str:
    if isinstance(obj, types.ModuleType):
        mod = obj.__name__
    else:
        mod = getattr(obj, "__module__", None) or ""
    if name == "PLANNERS" or any(mod == f"flexjoint.{m}" for m in _ARM_MODULES):
        return SECTION_TITLES["arms"]
    parts = mod.split(".")
    if len(parts) < 2 or parts[0] != "flexjoint":
        return "Package"
    sub = {"_pso": "optimize"}.get(parts[1], parts[1])
    return SECTION_TITLES.get(sub, sub.replace("_", " ").capitalize())


def _summary(obj) -> str:
    """The first paragraph of ``obj``'s docstring on one line (the API index's summary)."""
    doc = inspect.getdoc(obj) or ""
    first = doc.split("\n\n", 1)[0]
    return " ".join(first.split()) or "(no description)"


def _is_data(obj) -> bool:
    return not (isinstance(obj, types.ModuleType) or inspect.isclass(obj) or callable(obj))


def _page(name: str, obj) -> str:
    full = f"flexjoint.{name}"
    title = f"{full}\n{'=' * len(full)}\n\n"
    if isinstance(obj, types.ModuleType):
        alias = ""
        if obj.__name__ != full:  # re-exported module: make flexjoint.<name> a target too
            alias = (f".. py:module:: {full}\n\n``{full}`` is the module "
                     f":mod:`{obj.__name__}`.\n\n")
        return title + alias + f".. automodule:: {obj.__name__}\n   :members:\n"
    if inspect.isclass(obj):
        return (title + f".. currentmodule:: flexjoint\n\n.. autoclass:: {name}\n"
                "   :members:\n   :show-inheritance:\n")
    if callable(obj):
        return title + f".. currentmodule:: flexjoint\n\n.. autofunction:: {name}\n"
    return (title + f".. currentmodule:: flexjoint\n\n.. py:data:: {name}\n"
            f"   :value: {obj!r}\n\n   {type(obj).__name__} constant of the package.\n")


def write_api_pages(out: Path = HERE / "api") -> list[str]:
    """Write ``api/index.rst`` and one ``api/generated/flexjoint.<name>.rst`` per public name.

    Returns the names, in ``flexjoint.__all__`` order. Files are rewritten only when their
    text changes (incremental builds stay incremental).
    """
    names = [n for n in flexjoint.__all__ if n not in HIDDEN]
    gen = out / "generated"
    gen.mkdir(parents=True, exist_ok=True)
    wanted = set()
    sections: dict[str, list[str]] = {}
    for name in names:
        obj = getattr(flexjoint, name)
        sections.setdefault(_section(name, obj), []).append(name)
        path = gen / f"flexjoint.{name}.rst"
        wanted.add(path.name)
        _write(path, _page(name, obj))
    for stale in gen.glob("*.rst"):
        if stale.name not in wanted:
            stale.unlink()
    lines = ["API reference", "=============", "",
             "Every public name of :mod:`flexjoint` (``flexjoint.__all__``), grouped by the",
             "layer that defines it (models, trajectories, control, simulation, analysis,",
             "optimize, studies; the multi-link arm names together). Import them from the",
             "package root: ``import flexjoint as fj; fj.simulate(...)``.", "",
             ".. currentmodule:: flexjoint", ""]
    order = list(SECTION_TITLES.values()) + ["Package"]
    toc = []
    for title in sorted(sections, key=lambda t: (order.index(t) if t in order else 99, t)):
        members = sections[title]
        data = [n for n in members if _is_data(getattr(flexjoint, n))]
        documented = [n for n in members if n not in data]
        lines += [title, "-" * len(title), ""]
        for n in documented:  # the first line of the docstring (autosummary would cut
            # its summary at the first "eq. 2." of the paper's notation)
            lines += [f"* :py:obj:`{n}` — {_summary(getattr(flexjoint, n))}", ""]
        for n in data:
            lines += [f"* :data:`{n}` = ``{getattr(flexjoint, n)!r}``", ""]
        toc.append((title, members))
    for title, members in toc:  # one toctree per layer: the sidebar is grouped as well
        lines += [".. toctree::", "   :hidden:", f"   :caption: {title}", ""]
        lines += [f"   generated/flexjoint.{n}" for n in members] + [""]
    _write(out / "index.rst", "\n".join(lines))
    return names


def _write(path: Path, text: str) -> None:
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.write_text(text, encoding="utf-8")


def regenerate_hero() -> None:
    """The index's and the README's hero figure (``img/fig11_tracking.png``), regenerated
    from the code by :mod:`flexjoint.presentation.hero`; rewritten only when it changed."""
    from flexjoint.presentation import hero

    img = HERE / "img"
    before = {p: p.read_bytes() for p in (img / f"{hero.HERO_KEY}.png",
                                           img / f"{hero.HERO_KEY}.json") if p.exists()}
    with __import__("tempfile").TemporaryDirectory() as d:
        hero.write(Path(d))
        for path in before or (img / f"{hero.HERO_KEY}.png", img / f"{hero.HERO_KEY}.json"):
            fresh = (Path(d) / path.name).read_bytes()
            if before.get(path) != fresh:
                path.write_bytes(fresh)


write_api_pages()
regenerate_hero()
sys.path.insert(0, str(HERE))
from _commands import write_command_pages  # noqa: E402

write_command_pages(HERE, ROOT / "src" if (ROOT / "src" / "flexjoint").is_dir() else None)
