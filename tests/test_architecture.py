"""Meta-tests of the core's seams (issue 10).

* every public callable that takes ``**kwargs`` rejects an unknown keyword by name
  (python-control's ``kwargs_test.py`` idea: a new ``**kwargs`` function without an entry in
  :data:`KWARGS_CASES` fails :func:`test_every_kwargs_function_has_an_unknown_keyword_case`);
* imports point downward (layers) and the package has no import cycles;
* backend conformance: every registered backend that supports a problem runs it to the same
  answer (against scipy's DOP853 at tight tolerance) and fills ``success/status/message``;
* n = 1 identity: a minimal single-joint plant written here against the :class:`Plant`
  protocol only gives bit-identical results to the built-in one through the same driver.
"""

from __future__ import annotations

import ast
import inspect
import math
import warnings
from pathlib import Path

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
# layers and cycles
# ---------------------------------------------------------------------------------------------
LAYERS = [
    {"_version", "errors", "_math", "_polyexp", "_io", "config"},           # foundation
    {"models", "trajectories", "control", "_compiled"},                      # models
    {"simulation", "testing"},                                               # simulation
    {"analysis", "optimize", "codegen"},                                     # analysis
    {"studies", "experiments"},                                              # studies
    {"presentation", "cli", "app", "__main__", "__init__"},                  # presentation
]


def _layer(mod: str) -> int:
    top = mod.split(".")[1] if "." in mod else "__init__"
    for i, names in enumerate(LAYERS):
        if top in names:
            return i
    raise AssertionError(f"module {mod} is in no layer of LAYERS; add it")


def _module_imports():
    """``{module: {imported flexjoint modules}}`` of top-level (not lazy) imports."""
    out = {}
    for path in PKG.rglob("*.py"):
        rel = path.relative_to(PKG.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        mod = ".".join(parts)
        tree = ast.parse(path.read_text(encoding="utf-8"))
        deps = set()
        for node in tree.body:                          # module level only
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith(
                    "flexjoint"):
                base = PKG.parent / node.module.replace(".", "/")
                for a in node.names:                    # from flexjoint.x import submodule
                    if (base / a.name).is_dir() or (base / f"{a.name}.py").exists():
                        deps.add(f"{node.module}.{a.name}")
                    else:
                        deps.add(node.module)
            elif isinstance(node, ast.Import):
                deps |= {a.name for a in node.names if a.name.startswith("flexjoint")}
        out[mod] = deps
    return out


def test_imports_point_downward():
    bad = []
    for mod, deps in _module_imports().items():
        if mod == "flexjoint":
            continue
        for d in deps:
            if d == "flexjoint" or _layer(d) > _layer(mod):
                bad.append(f"{mod} -> {d}")
    assert not bad, "imports pointing up a layer:\n" + "\n".join(sorted(bad))


def test_no_import_cycles():
    graph = _module_imports()
    mods = set(graph)

    def resolve(d):
        while d not in mods and "." in d:
            d = d.rsplit(".", 1)[0]
        return d

    edges = {m: {resolve(d) for d in ds if resolve(d) != m and resolve(d) != "flexjoint"}
             for m, ds in graph.items()}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for n in edges.get(m, ()):
            if state.get(n) == 1:
                raise AssertionError("import cycle: " + " -> ".join(stack[stack.index(n):] + [n]))
            if n not in state:
                visit(n)
        stack.pop()
        state[m] = 2

    for m in sorted(edges):
        if m not in state:
            visit(m)


# ---------------------------------------------------------------------------------------------
# backend conformance
# ---------------------------------------------------------------------------------------------
def _problems():
    return {
        "fixed-time": (_fixed(T_s=2.0), REF, None),
        "fixed-time-disturbed": (_fixed(T_s=1.0), REF, fj.Disturbance.step(1.0, 1.0)),
    }


@pytest.mark.parametrize("backend", sorted(available_backends()))
@pytest.mark.parametrize("case", sorted(_problems()))
def test_backend_conformance(backend, case):
    """Every registered backend that supports the problem: same grid, same answer as the
    scipy DOP853 reference (rtol 1e-11), ``success``/``status``/``message`` filled."""
    ctrl, ref, dist = _problems()[case]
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


@pytest.mark.parametrize("backend", ["rk4", "rk4-zoh", "rk4-compiled", "rk4-zoh-compiled",
                                     "dopri-compiled", "dop853-compiled"])
def test_backend_failure_is_reported_not_raised_with_flag(backend):
    """on_failure='flag': a diverging member is reported in status/message, not raised, and
    the healthy member is untouched (equal to its run alone)."""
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


def test_minimal_protocol_plant_satisfies_protocol_and_reproduces_single_joint():
    mine = _MinimalJoint(P)
    assert isinstance(mine, Plant) and isinstance(FlexibleJoint(P), Plant)
    for ctrl in (_fixed(), fj.FiniteTimeNTSMC()):
        a = simulate(mine, ctrl, REF, (0.0, 1.0), dt=1e-3, solver="rk4",
                     initial_condition="on_reference")
        b = simulate(P, ctrl, REF, (0.0, 1.0), dt=1e-3, solver="rk4",
                     initial_condition="on_reference")
        np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-13)
        np.testing.assert_allclose(a.e1, b.e1, rtol=0, atol=1e-13)
        assert a.n_joints == 1 and a.e1.shape == b.e1.shape == (a.t.size,)
        np.testing.assert_array_equal(a.per_joint("e1")[..., 0], a.e1)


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

    for ctrl in (_fixed(), fj.FiniteTimeNTSMC()):
        two = simulate(Two(), ctrl, Plan(), (0.0, 1.0), dt=1e-3, solver="rk4")
        assert two.e1.shape == (two.t.size, 2) and two.n_joints == 2
        one = simulate(P, ctrl, REF, (0.0, 1.0), dt=1e-3, solver="rk4")
        half = fj.HOTP(4.2146e-3, 2.928, 0.5 * REF.start, 0.5 * REF.end)
        other = simulate(P2, ctrl, half, (0.0, 1.0), dt=1e-3, solver="rk4")
        np.testing.assert_allclose(two.e1[:, 0], one.e1, rtol=0, atol=1e-13)
        np.testing.assert_allclose(two.link_angles[:, 0], one.link_angle, rtol=0, atol=1e-13)
        np.testing.assert_allclose(two.e1[:, 1], other.e1, rtol=0, atol=1e-11)
        np.testing.assert_allclose(two.tau[:, 1], other.tau, rtol=0, atol=1e-8)
