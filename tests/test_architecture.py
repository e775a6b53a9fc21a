"""Meta-tests of the core's seams (issue 10).

* every public callable that takes ``**kwargs`` rejects an unknown keyword by name
  (python-control's ``kwargs_test.py`` idea: a new ``**kwargs`` function without an entry in
  :data:`KWARGS_CASES` fails :func:`test_every_kwargs_function_has_an_unknown_keyword_case`);
* imports point downward (layers) and the package has no import cycles, counting the imports
  inside functions and ``importlib`` calls (issue 22);
* backend conformance: every registered backend that supports a problem runs it to the same
  answer (against scipy's DOP853 at tight tolerance) and fills ``success/status/message``;
* n = 1 identity: a minimal single-joint plant written here against the :class:`Plant`
  protocol only gives bit-identical results to the built-in one through the same driver.
"""

from __future__ import annotations

import ast
import functools
import inspect
import math
import textwrap
import warnings
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest

import flexjoint as fj
from flexjoint.errors import DoubtfulSettingWarning, UnknownKeywordError, UnknownOptionError
from flexjoint.models.plant import FlexibleJoint, Plant
from flexjoint.simulation import available_backends, get_backend, simulate
from flexjoint.simulation.problem import SolverOptions, build_problem

P = fj.JointParams.paper()
REF = fj.HOTP(4.2146e-3, 2.928, math.radians(5), math.radians(45))
PKG = Path(fj.__file__).parent


def _fixed(**kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        return fj.FixedTimeNTSMC(**kw)


# ---------------------------------------------------------------------------------------------
# unknown keywords
# ---------------------------------------------------------------------------------------------
KWARGS_CASES = {
    "simulate": lambda **kw: fj.simulate(P, _fixed(), REF, (0.0, 0.01), dt=1e-3, **kw),
    "optimize_hotp": lambda **kw: fj.optimize_hotp(P, iterations=2, n_particles=3, rng=0,
                                                   **kw),
}
CLASS_CASES = {
    "JointParams": lambda **kw: fj.JointParams(K=1.0, J_m=1.0, J_l=1.0, Mgl=0.0, **kw),
    "FixedTimeNTSMC": lambda **kw: _fixed(**kw),
    "FiniteTimeNTSMC": lambda **kw: fj.FiniteTimeNTSMC(**kw),
    "Disturbance": lambda **kw: fj.Disturbance(**kw),
}
_EXCEPTIONS_AND_BASES = {"FlexjointError", "InvalidParameterError", "InvalidTypeError",
                         "UnknownOptionError", "UnknownKeywordError", "SimulationDivergedError",
                         "DoubtfulSettingWarning", "DeprecatedOptionWarning", "Trajectory",
                         "Controller"}


def _kwargs_callables():
    for name in fj.__all__:
        obj = getattr(fj, name)
        if name in _EXCEPTIONS_AND_BASES or inspect.ismodule(obj):
            continue
        f = obj.__init__ if inspect.isclass(obj) else obj
        if not callable(f):
            continue
        try:
            sig = inspect.signature(f)
        except (TypeError, ValueError):
            continue
        if any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values()):
            yield name


def test_every_kwargs_function_has_an_unknown_keyword_case():
    missing = sorted(set(_kwargs_callables()) - set(KWARGS_CASES) - set(CLASS_CASES))
    assert not missing, f"add an unknown-keyword case for {missing} to KWARGS_CASES"


@pytest.mark.parametrize("name", sorted({**KWARGS_CASES, **CLASS_CASES}))
def test_unknown_keyword_is_rejected_by_name(name):
    case = {**KWARGS_CASES, **CLASS_CASES}[name]
    with pytest.raises(TypeError, match="definitely_not_an_option"):
        case(definitely_not_an_option=1)


def test_simulate_rejects_misspelt_option_with_a_suggestion():
    with pytest.raises(UnknownKeywordError, match="rtol"):
        fj.simulate(P, _fixed(), REF, (0.0, 0.01), dt=1e-3, rtoll=1e-6)
    with pytest.raises(UnknownOptionError, match="max_steps"):
        fj.simulate(P, _fixed(), REF, (0.0, 0.01), options={"max_step": 10})


# ---------------------------------------------------------------------------------------------
# layers and cycles, at run time: every import statement counts, also those inside functions
# (deferred) and ``importlib.import_module("...")`` calls; only ``if TYPE_CHECKING:`` is free
# ---------------------------------------------------------------------------------------------
LAYERS = [
    {"_version", "errors", "_math", "_polyexp", "_pso", "_io", "_net", "config",
     "vocabulary"},                                                           # foundation
    {"models", "trajectories", "control", "_compiled"},                      # models
    {"simulation", "testing"},                                               # simulation
    {"analysis", "optimize", "codegen"},                                     # analysis
    {"studies", "experiments"},                                              # studies
    {"presentation", "cli", "app", "__main__", "__init__"},                  # presentation
]
#: modules allowed to import a computed name (the top package's lazy exports, the CLI's
#: subcommand table); any other ``import_module(<not a string literal>)`` fails the test
DYNAMIC_IMPORTERS = {"flexjoint", "flexjoint.cli"}


class ImportEdge(NamedTuple):
    src: str
    dst: str
    line: int
    deferred: bool        # inside a function body (runs when called, not at import)
    implicit: bool = False  # the package ``__init__`` that importing a submodule runs first

    def __str__(self):
        how = " (implicit: package init)" if self.implicit else (
            " (deferred)" if self.deferred else "")
        return f"{self.src}:{self.line} -> {self.dst}{how}"


def _is_type_checking(test) -> bool:
    return getattr(test, "id", None) == "TYPE_CHECKING" or getattr(
        test, "attr", None) == "TYPE_CHECKING"


def _parse(path: Path) -> ast.Module:
    """The parsed module (cached on path, mtime and size: two checkers read every file)."""
    st = path.stat()
    return _parse_cached(str(path), st.st_mtime_ns, st.st_size)


@functools.cache
def _parse_cached(path: str, mtime_ns: int, size: int) -> ast.Module:
    return ast.parse(Path(path).read_text(encoding="utf-8"))


def _walk(tree):
    """``(node, deferred)`` for every node, skipping the bodies of ``if TYPE_CHECKING:``."""
    todo = [(tree, False)]
    while todo:
        node, deferred = todo.pop()
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child.test):
                todo.extend((c, deferred) for c in child.orelse)
                continue
            d = deferred or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef,
                                               ast.Lambda))
            yield child, d
            todo.append((child, d))


def import_graph(root: Path):
    """All imports of the package at ``root`` between its own modules.

    Returns ``(modules, edges, dynamic)``: the dotted module names, the :class:`ImportEdge`
    list and ``[(module, line)]`` of ``import_module``/``__import__`` calls whose argument is
    not a string literal.
    """
    root = Path(root)
    pkg = root.name
    files = {}
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(root.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        files[".".join(parts)] = path

    def resolve(name):
        while name not in files and "." in name:
            name = name.rsplit(".", 1)[0]
        return name if name in files else None

    edges, dynamic = [], []
    for mod, path in files.items():
        here = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        for node, deferred in _walk(_parse(path)):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = here.split(".")[:len(here.split(".")) - node.level + 1]
                    base = ".".join(up + ([node.module] if node.module else []))
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in files else base
                           for a in node.names]
            elif isinstance(node, ast.Call):
                f = node.func
                if (getattr(f, "attr", None) or getattr(f, "id", None)) in (
                        "import_module", "__import__") and node.args:
                    arg = node.args[0]
                    if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
                        targets = [arg.value]
                    else:
                        dynamic.append((mod, node.lineno))
            for t in targets:
                if t != pkg and not t.startswith(pkg + "."):
                    continue
                dst = resolve(t)
                if dst is None or dst == mod:
                    continue
                edges.append(ImportEdge(mod, dst, node.lineno, deferred))
                # importing pkg.sub.mod first runs pkg.sub's __init__ (unless mod is inside it)
                parts = dst.split(".")
                for k in range(2, len(parts)):
                    parent = ".".join(parts[:k])
                    if parent in files and not (mod + ".").startswith(parent + "."):
                        edges.append(ImportEdge(mod, parent, node.lineno, deferred, True))
    return sorted(files), edges, dynamic


def _top(mod: str) -> str:
    return mod.split(".")[1] if "." in mod else "__init__"


def _layer(mod: str, layers=LAYERS) -> int:
    for i, names in enumerate(layers):
        if _top(mod) in names:
            return i
    raise AssertionError(f"module {mod} is in no layer of LAYERS; add it")


def upward_edges(edges, layers=LAYERS) -> list[ImportEdge]:
    """Edges to a higher layer; the top package itself (``import flexjoint as fj``) counts
    as the top layer, so only the presentation layer may import it."""
    return [e for e in edges if _top(e.src) != "__init__"
            and _layer(e.dst, layers) > _layer(e.src, layers)]


def cycles(nodes, pairs) -> list[list[str]]:
    """Strongly connected components with more than one node (Tarjan, iterative)."""
    adj: dict[str, set[str]] = {n: set() for n in nodes}
    for a, b in pairs:
        if a != b:
            adj.setdefault(a, set()).add(b)
            adj.setdefault(b, set())
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out = []
    for start in sorted(adj):
        if start in index:
            continue
        work = [(start, iter(sorted(adj[start])))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on.add(start)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(adj[w]))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    out.append(sorted(comp))
    return out


def module_cycles(modules, edges, top="flexjoint"):
    """Module-level cycles, deferred imports included; the top package (whose lazy
    ``__getattr__`` may import anything) is left out: an import of it is upward instead."""
    return cycles([m for m in modules if m != top],
                  [(e.src, e.dst) for e in edges if top not in (e.src, e.dst)])


def package_cycles(edges):
    """Cycles between the top-level subpackages/modules (``analysis``, ``optimize``, ...)."""
    pairs = [(_top(e.src), _top(e.dst)) for e in edges
             if "__init__" not in (_top(e.src), _top(e.dst))]
    return cycles({p for pair in pairs for p in pair}, pairs)


def _explain(cyc, edges, key=lambda m: m):
    members = set(cyc)
    inside = sorted({str(e) for e in edges if key(e.src) in members and key(e.dst) in members
                     and key(e.src) != key(e.dst)})
    return " <-> ".join(cyc) + ":\n    " + "\n    ".join(inside)


@pytest.fixture(scope="module")
def graph():
    return import_graph(PKG)


def test_imports_point_downward(graph):
    _, edges, _ = graph
    bad = sorted({str(e) for e in upward_edges(edges)})
    assert not bad, "imports pointing up a layer:\n" + "\n".join(bad)


def test_no_module_import_cycles_counting_deferred_imports(graph):
    modules, edges, _ = graph
    found = module_cycles(modules, edges)
    assert not found, "import cycles:\n" + "\n".join(_explain(c, edges) for c in found)


def test_no_package_import_cycles(graph):
    _, edges, _ = graph
    found = package_cycles(edges)
    assert not found, "package cycles:\n" + "\n".join(
        _explain(c, edges, key=_top) for c in found)


def test_only_known_modules_import_a_computed_name(graph):
    _, _, dynamic = graph
    bad = [f"{m}:{line}" for m, line in dynamic if m not in DYNAMIC_IMPORTERS]
    assert not bad, ("import_module(<not a literal>) escapes the layering test: "
                     + ", ".join(bad))


def test_the_graph_sees_function_level_imports(graph):
    """The walker reads deferred imports (there are hundreds) and their line numbers."""
    _, edges, _ = graph
    deferred = [e for e in edges if e.deferred and not e.implicit]
    assert len(deferred) > 100
    e = next(e for e in deferred if e.src == "flexjoint.studies.sweep"
             and e.dst == "flexjoint.studies.arm_sweep")
    line = (PKG / "studies" / "sweep.py").read_text(encoding="utf-8").splitlines()[e.line - 1]
    assert "arm_sweep" in line


def _write(root: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(textwrap.dedent(text), encoding="utf-8")
    return root


def test_checker_finds_deferred_upward_imports_and_deferred_cycles(tmp_path):
    """The checker on a tiny package: low -> high only inside functions (an import statement,
    an ``importlib`` call, a relative import) must be upward edges and make cycles; an
    ``if TYPE_CHECKING:`` import must not count."""
    root = _write(tmp_path / "pkgx", {
        "__init__.py": "",
        "low/__init__.py": "",
        "low/a.py": """
            from typing import TYPE_CHECKING
            if TYPE_CHECKING:
                from pkgx.high.c import Thing
            def f():
                from pkgx.high import b
                return b
            """,
        "low/d.py": """
            import importlib
            def g():
                return importlib.import_module("pkgx.high.c")
            def h(name):
                return importlib.import_module(name)
            """,
        "low/e.py": """
            def k():
                from ..high import c
                from . import d
                return c, d
            """,
        "high/__init__.py": "",
        "high/b.py": "from pkgx.low import a\n",
        "high/c.py": "import pkgx.low.d\nimport pkgx.low.e\n",
        "high/z.py": "import pkgx\n",
    })
    layers = [{"low"}, {"high"}, {"__init__"}]
    modules, edges, dynamic = import_graph(root)
    assert "pkgx.low.a" in modules and dynamic == [("pkgx.low.d", 6)]
    up = {(e.src, e.dst) for e in upward_edges(edges, layers)}
    assert ("pkgx.low.a", "pkgx.high.b") in up          # deferred import statement
    assert ("pkgx.low.a", "pkgx.high") in up            # ... and the package init it runs
    assert ("pkgx.low.d", "pkgx.high.c") in up          # importlib call
    assert ("pkgx.low.e", "pkgx.high.c") in up          # relative deferred import
    assert ("pkgx.high.z", "pkgx") in up                # the top package is the top layer
    assert not any(e.dst == "pkgx.high.c" and e.src == "pkgx.low.a" for e in edges)
    assert all(e.deferred for e in edges if e.src.startswith("pkgx.low"))
    assert ("pkgx.low.e", "pkgx.low.d") in {(e.src, e.dst) for e in edges}
    found = module_cycles(modules, edges, top="pkgx")
    assert ["pkgx.high.b", "pkgx.low.a"] in found
    assert ["pkgx.high.c", "pkgx.low.d", "pkgx.low.e"] in found
    pkgs = [(_top(e.src), _top(e.dst)) for e in edges if "__init__" not in (_top(e.src),
                                                                            _top(e.dst))]
    assert cycles({p for pr in pkgs for p in pr}, pkgs) == [["high", "low"]]
    assert package_cycles(edges) == [["high", "low"]]
    # the same package without the deferred imports is clean
    for rel in ("low/a.py", "low/d.py", "low/e.py"):
        (root / rel).write_text("X = 1\n", encoding="utf-8")
    modules, edges, dynamic = import_graph(root)
    assert not upward_edges(edges, layers) or all(
        e.src == "pkgx.high.z" for e in upward_edges(edges, layers))
    assert module_cycles(modules, edges, top="pkgx") == [] and package_cycles(edges) == []


def _top_level_names(tree) -> set[str] | None:
    """Names a module defines at import time (``None``: it has a module ``__getattr__``)."""
    names: set[str] = set()
    todo = list(tree.body)
    while todo:
        node = todo.pop()
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            if node.name == "__getattr__":
                return None
            names.add(node.name)
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names |= {(a.asname or a.name).split(".")[0] for a in node.names}
        elif isinstance(node, (ast.Assign, ast.AnnAssign, ast.AugAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for t in targets:
                names |= {n.id for n in ast.walk(t) if isinstance(n, ast.Name)}
        elif isinstance(node, (ast.If, ast.Try, ast.With)):
            for field in ("body", "orelse", "finalbody", "handlers"):
                for c in getattr(node, field, []):
                    todo.extend(c.body if isinstance(c, ast.ExceptHandler) else [c])
    return names


def broken_imports(root: Path) -> list[str]:
    """``from pkg.x import name`` (at any depth, deferred too) where ``pkg.x`` is no module or
    defines no ``name``, and ``import pkg.x`` of a module that does not exist: the imports
    that fail only when the function runs."""
    root = Path(root)
    pkg = root.name
    files, trees = {}, {}
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(root.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        files[".".join(parts)] = path
    for mod, path in files.items():
        trees[mod] = _parse(path)
    defined = {mod: _top_level_names(tree) for mod, tree in trees.items()}
    bad = []
    for mod, tree in trees.items():
        here = mod if files[mod].name == "__init__.py" else mod.rpartition(".")[0]
        for node, _ in _walk(tree):
            if isinstance(node, ast.Import):
                for a in node.names:
                    if a.name.startswith(pkg + ".") and a.name not in files:
                        bad.append(f"{mod}:{node.lineno}: import {a.name} (no such module)")
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = here.split(".")[:len(here.split(".")) - node.level + 1]
                    base = ".".join(up + ([node.module] if node.module else []))
                if base != pkg and not base.startswith(pkg + "."):
                    continue
                if base not in files:
                    bad.append(f"{mod}:{node.lineno}: from {base} (no such module)")
                    continue
                names = defined[base]
                for a in node.names:
                    if (a.name != "*" and f"{base}.{a.name}" not in files and names is not None
                            and a.name not in names):
                        bad.append(f"{mod}:{node.lineno}: from {base} import {a.name} "
                                   f"({base} defines no {a.name!r})")
    return bad


def test_every_import_of_the_package_resolves():
    """A deferred import of a renamed helper fails only when its function runs (the broken
    ``flexjoint sweep --config`` of issue 22); read them all statically."""
    bad = broken_imports(PKG)
    assert not bad, "imports that would fail when run:\n" + "\n".join(bad)


def test_broken_import_checker_finds_a_renamed_helper(tmp_path):
    root = _write(tmp_path / "pkgy", {
        "__init__.py": "",
        "common.py": "def load_quiet():\n    pass\n",
        "lazy.py": "def __getattr__(name):\n    return name\n",
        "cmd.py": """
            def run():
                from pkgy.common import _load_old_name
                from pkgy.common import load_quiet
                from pkgy.lazy import anything
                from pkgy import common, gone
                import pkgy.nowhere
            """,
    })
    assert broken_imports(root) == [
        "pkgy.cmd:3: from pkgy.common import _load_old_name (pkgy.common defines no "
        "'_load_old_name')",
        "pkgy.cmd:6: from pkgy import gone (pkgy defines no 'gone')",
        "pkgy.cmd:7: import pkgy.nowhere (no such module)"]


# ---------------------------------------------------------------------------------------------
# backend conformance
# ---------------------------------------------------------------------------------------------
def _sample_time(backend: str) -> float:
    """The controller model a backend integrates: sampled at the 1 ms step for "*-zoh",
    continuous (0) for the others."""
    return 1e-3 if "zoh" in backend else 0.0


_fixed_model = _fixed


def _problems():
    return {
        "fixed-time": (dict(T_s=2.0), REF, None),
        "fixed-time-disturbed": (dict(T_s=1.0), REF, fj.Disturbance.step(1.0, 1.0)),
    }


@pytest.mark.slow
@pytest.mark.parametrize("backend", sorted(available_backends()))
@pytest.mark.parametrize("case", sorted(_problems()))
def test_backend_conformance(backend, case):
    """Every registered backend that supports the problem: same grid, same answer as the
    scipy DOP853 reference (rtol 1e-11), ``success``/``status``/``message`` filled."""
    gains, ref, dist = _problems()[case]
    # the "*-zoh" backends integrate the sampled loop (the controller sampled at the step),
    # the others the continuous one (sample_time=0); scipy integrates either
    ctrl = _fixed(**gains, sample_time=_sample_time(backend))
    kw = dict(t_span=(0.0, 2.0), dt=1e-3, disturbance=dist)
    opts = SolverOptions.from_mapping(None, dt=1e-3)
    problem = build_problem(P, ctrl, ref, (0.0, 2.0), disturbance=dist, options=opts)
    b = get_backend(backend)
    if b.supports(problem) is not None:
        pytest.skip(f"{backend}: {b.supports(problem)}")
    ref_run = simulate(P, ctrl, ref, solver="scipy", rtol=1e-11, atol=1e-13, **kw)
    run = simulate(P, ctrl, ref, solver=backend, rtol=1e-10, atol=1e-12, **kw)
    np.testing.assert_array_equal(run.t, ref_run.t)
    # fixed step 1e-3 (RK4: 4th order; ZOH: first order in dt) vs adaptive
    tol = 2e-3 if "zoh" in backend else 1e-6
    if dist is not None and b.fixed_step:       # a step in d: RK4 drops to low order there
        tol = 1e-2 if "zoh" in backend else 1e-4
    np.testing.assert_allclose(run.x, ref_run.x, rtol=0, atol=tol)
    assert run.success and int(np.asarray(run.status)) == 0 and run.message
    assert run.metadata["integrator"] == backend


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["rk4", "rk4-zoh", "rk4-compiled", "rk4-zoh-compiled",
                                     "dopri-compiled", "dop853-compiled"])
def test_backend_failure_is_reported_not_raised_with_flag(backend):
    """on_failure='flag': a diverging member is reported in status/message, not raised, and
    the healthy member is untouched (equal to its run alone)."""
    def _fixed(**kw):
        return _fixed_model(**kw, sample_time=_sample_time(backend))

    plants = [P, P.replace(K=1e-6, J_m=1e-9)]
    r = simulate(plants, [_fixed(), _fixed()], REF, (0.0, 0.5), model=P, dt=1e-3,
                 on_failure="flag", solver=backend, max_abs_state=1e3)
    assert not r.success and r.status[0] == 0 and r.status[1] != 0
    assert "failed" in r.message
    alone = simulate(P, _fixed(), REF, (0.0, 0.5), dt=1e-3, solver=backend)
    np.testing.assert_allclose(r.x[:, 0], alone.x, rtol=0, atol=1e-12)
    with pytest.raises(fj.SimulationDivergedError):
        simulate(plants, [_fixed(), _fixed()], REF, (0.0, 0.5), model=P, dt=1e-3,
                 solver=backend, max_abs_state=1e3)


# ---------------------------------------------------------------------------------------------
# n = 1 identity: the driver only uses the Plant protocol
# ---------------------------------------------------------------------------------------------
class _MinimalJoint:
    """The single joint of eq. 2 written from the paper, against the protocol only."""

    n_joints = 1

    def __init__(self, p):
        self.p = p

    def dynamics(self, t, x, tau, d=0.0):
        p = self.p
        q, qd, th, thd = x[..., 0:1], x[..., 1:2], x[..., 2:3], x[..., 3:4]
        tau = np.asarray(tau, float)
        return np.concatenate(np.broadcast_arrays(
            qd, (p.K * (th - q) - p.Mgl * np.sin(q)) / p.J_l,
            thd, (tau + d - p.K * (th - q)) / p.J_m), axis=-1)

    def gravity(self, q):
        return self.p.Mgl * np.sin(q)

    def static_motor_angle(self, q):
        return q + self.gravity(q) / self.p.K

    def motor_model(self):
        return np.array([self.p.K]), np.array([self.p.J_m])

    def motor_drift(self, x):
        return self.p.K / self.p.J_m * (x[..., 2:3] - x[..., 0:1])


@pytest.mark.slow
def test_minimal_protocol_plant_satisfies_protocol_and_reproduces_single_joint():
    mine = _MinimalJoint(P)
    assert isinstance(mine, Plant) and isinstance(FlexibleJoint(P), Plant)
    # the continuous loops (numpy "rk4")
    for ctrl in (_fixed(sample_time=0.0), fj.FiniteTimeNTSMC(sample_time=0.0)):
        a = simulate(mine, ctrl, REF, (0.0, 1.0), dt=1e-3, solver="rk4",
                     initial_condition="on_reference")
        b = simulate(P, ctrl, REF, (0.0, 1.0), dt=1e-3, solver="rk4",
                     initial_condition="on_reference")
        np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-13)
        np.testing.assert_allclose(a.e1, b.e1, rtol=0, atol=1e-13)
        assert a.n_joints == 1 and a.e1.shape == b.e1.shape == (a.t.size,)
        np.testing.assert_array_equal(a.per_joint("e1")[..., 0], a.e1)


@pytest.mark.slow
def test_two_uncoupled_joints_equal_two_single_joint_runs():
    """An n = 2 protocol plant of two uncoupled joints (numpy backend) equals the two
    single-joint runs: the per-joint controller layout (..., n) is right."""
    P2 = P.replace(K=80.0, Mgl=5.0)

    class Two:
        n_joints = 2

        def __init__(self):
            self.j = (FlexibleJoint(P), FlexibleJoint(P2))

        def _split(self, x):
            return [x[..., [i, 2 + i, 4 + i, 6 + i]] for i in range(2)]

        def dynamics(self, t, x, tau, d=0.0):
            d = np.broadcast_to(np.asarray(d, float), np.shape(tau))
            parts = [j.dynamics(t, xi, tau[..., i:i + 1], d[..., i:i + 1])
                     for i, (j, xi) in enumerate(zip(self.j, self._split(x), strict=True))]
            return np.concatenate([np.concatenate([p[..., k:k + 1] for p in parts], axis=-1)
                                   for k in range(4)], axis=-1)

        def gravity(self, q):
            return np.concatenate([j.gravity(q[..., i:i + 1]) for i, j in enumerate(self.j)],
                                  axis=-1)

        def static_motor_angle(self, q):
            return q + self.gravity(q) / np.array([P.K, P2.K])

        def motor_model(self):
            return np.array([P.K, P2.K]), np.array([P.J_m, P2.J_m])

        def motor_drift(self, x):
            K, B = self.motor_model()
            return K / B * (x[..., 4:6] - x[..., 0:2])

    class Plan:
        t_f = REF.t_f

        def evaluate(self, t, order=2):
            r = REF.evaluate(t, order)
            return np.stack([r, 0.5 * r], axis=-1)

    # the continuous loops (numpy "rk4")
    for ctrl in (_fixed(sample_time=0.0), fj.FiniteTimeNTSMC(sample_time=0.0)):
        two = simulate(Two(), ctrl, Plan(), (0.0, 1.0), dt=1e-3, solver="rk4")
        assert two.e1.shape == (two.t.size, 2) and two.n_joints == 2
        one = simulate(P, ctrl, REF, (0.0, 1.0), dt=1e-3, solver="rk4")
        half = fj.HOTP(4.2146e-3, 2.928, 0.5 * REF.start, 0.5 * REF.end)
        other = simulate(P2, ctrl, half, (0.0, 1.0), dt=1e-3, solver="rk4")
        np.testing.assert_allclose(two.e1[:, 0], one.e1, rtol=0, atol=1e-13)
        np.testing.assert_allclose(two.link_angles[:, 0], one.link_angle, rtol=0, atol=1e-13)
        np.testing.assert_allclose(two.e1[:, 1], other.e1, rtol=0, atol=1e-11)
        np.testing.assert_allclose(two.tau[:, 1], other.tau, rtol=0, atol=1e-8)
