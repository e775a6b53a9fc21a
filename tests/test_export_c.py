"""The laws exported as C99 (flexjoint.codegen, `flexjoint export-c`, examples/digital/main.c).

Every check compiles the generated C with the system compiler (``cc -O2 -std=c99``), loads it
with ctypes and compares it with the Python law evaluated independently; skipped (with the
reason) where no C compiler exists. Tolerances:

* law on random states: ``|C − Py| <= 1e-12 · max(|Py|, floor)`` per output, with the absolute
  floors ``_FLOOR`` (u, τ, s, z_dot near zero, where a relative error means nothing);
* closed loop (C law inside the Python sampled loop, and main.c's C plant loop) against the
  Python sampled loop (``rk4-zoh``, same period): every metric to 1e-9 relative (+1e-12
  absolute); convergence and reaching times equal (they are sample instants).
"""

from __future__ import annotations

import ctypes
import json
import math
import subprocess
import warnings
from pathlib import Path

import numpy as np
import pytest

from flexjoint.cli.export import CompileError, compile_c, find_compiler
from flexjoint.codegen import export_c
from flexjoint.control import FiniteTimeNTSMC, FixedTimeNTSMC
from flexjoint.control.base import Controller
from flexjoint.control.pd_feedforward import MotorPDFeedforward
from flexjoint.errors import InvalidParameterError
from flexjoint.models.arm import ElasticJointArm
from flexjoint.models.params import JointParams
from flexjoint.models.plant import FlexibleJoint
from flexjoint.simulation import simulate
from flexjoint.trajectories import HOTP
from flexjoint.trajectories.arm_feedforward import ArmMotorReference
from flexjoint.trajectories.base import Trajectory
from flexjoint.trajectories.joint_space import JointSpacePlan
from flexjoint.trajectories.polynomial import Cubic, quintic

ROOT = Path(__file__).resolve().parents[1]
CC = find_compiler()
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler (cc or $CC) on this machine: "
                                                 "the C export tests need one")
T = 5e-4
P = JointParams.paper()
PLAN = HOTP(4.2146e-3, 2.928, math.radians(5.0), math.radians(45.0))
N_RANDOM = 10_000
RTOL = 1e-12
_FLOOR = {"u": 1e-9, "tau": 1e-8, "s": 1e-12, "z_dot": 1e-9}


def _fixed_time(**kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")          # the paper's xi = 0.55 is outside (0, 1/e)
        return FixedTimeNTSMC(**kw)


def _pd_case(plan=PLAN, mode="exact"):
    arm = ElasticJointArm.single_joint(P)
    mref = ArmMotorReference(arm, JointSpacePlan([plan]), mode)
    return MotorPDFeedforward.for_arm(arm, mref), mref, arm


#: name -> (controller, reference, model, feedforward)
CASES = {
    "fixed-time": lambda: (_fixed_time(), PLAN, P, "none"),
    "fixed-time-literal-static": lambda: (_fixed_time(fe1="literal", xi=0.3, T_s=2.0),
                                          quintic(2.0, 0.1, 1.0), P, "static"),
    "finite-time": lambda: (FiniteTimeNTSMC(), PLAN, P, "none"),
    "finite-time-cubic-static": lambda: (FiniteTimeNTSMC(q1=40.0, omega=10.0),
                                         Cubic(2.5, -0.2, 0.6), P, "static"),
    "pd-feedforward": lambda: (*_pd_case(), "none"),
    "pd-feedforward-static": lambda: (*_pd_case(quintic(2.0, 0.0, 0.5), "static"), "none"),
}


# ------------------------------------------------------------------------- ctypes binding
class Meas(ctypes.Structure):
    _fields_ = [("q", ctypes.c_double * 1), ("qd", ctypes.c_double * 1),
                ("theta", ctypes.c_double * 1), ("thetad", ctypes.c_double * 1)]


class State(ctypes.Structure):
    _fields_ = [("z", ctypes.c_double * 1), ("k", ctypes.c_ulong)]


class Out(ctypes.Structure):
    _fields_ = [(n, ctypes.c_double * 1) for n in ("u", "tau", "s", "e1", "e2", "phi")] + \
               [("ref", ctypes.c_double * 3), ("z_dot", ctypes.c_double * 1)]


class CLib:
    """The compiled law: ``evaluate(t, x, z) -> Out``, ``step(state, x, t) -> tau``."""

    def __init__(self, path: Path, prefix: str = "fj"):
        self.lib = ctypes.CDLL(str(path))
        self._eval = getattr(self.lib, f"{prefix}_evaluate")
        self._eval.argtypes = [ctypes.POINTER(State), ctypes.POINTER(Meas), ctypes.c_double,
                               ctypes.POINTER(Out)]
        self._step = getattr(self.lib, f"{prefix}_step")
        self._step.argtypes = [ctypes.POINTER(State), ctypes.POINTER(Meas), ctypes.c_double,
                               ctypes.POINTER(ctypes.c_double)]
        self._init = getattr(self.lib, f"{prefix}_init")
        self._init.argtypes = [ctypes.POINTER(State)]
        self._ref = getattr(self.lib, f"{prefix}_reference")
        self._ref.argtypes = [ctypes.c_double, ctypes.POINTER(ctypes.c_double)]

    @staticmethod
    def meas(x) -> Meas:
        m = Meas()
        m.q[0], m.qd[0], m.theta[0], m.thetad[0] = (float(v) for v in x)
        return m

    def evaluate(self, t, x, z=0.0) -> Out:
        st, out = State(), Out()
        st.z[0] = z
        self._eval(ctypes.byref(st), ctypes.byref(self.meas(x)), float(t), ctypes.byref(out))
        return out

    def new_state(self) -> State:
        st = State()
        self._init(ctypes.byref(st))
        return st

    def step(self, st: State, x, t) -> float:
        tau = (ctypes.c_double * 1)()
        self._step(ctypes.byref(st), ctypes.byref(self.meas(x)), float(t), tau)
        return tau[0]

    def reference(self, t) -> np.ndarray:
        r = (ctypes.c_double * 3)()
        self._ref(float(t), r)
        return np.array(r[:])


def _build(law, folder: Path, *, extra_sources=(), exe=None, shared=True) -> Path:
    """Write the law into ``folder`` and compile it; a compiler error fails the test with
    the compiler's first error line."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in law.files().items():
        (folder / name).write_text(text)
    srcs = [*extra_sources, folder / law.source_name]
    out = folder / (exe or f"lib{law.prefix}.so")
    try:
        return compile_c(srcs, out, shared=shared, cc=CC, extra=("-I", str(folder)))
    except CompileError as exc:
        pytest.fail(f"the generated C does not compile: {exc.first_error}")


@pytest.fixture(scope="module")
def compiled(tmp_path_factory):
    cache = {}

    def get(name):
        if name not in cache:
            ctrl, ref, model, ff = CASES[name]()
            law = export_c(ctrl, ref, model, sample_time=T, feedforward=ff)
            lib = CLib(_build(law, tmp_path_factory.mktemp(name)))
            cache[name] = (lib, law, ctrl, ref, model, ff)
        return cache[name]

    return get


# ------------------------------------------------------------------------- the law itself
def _random_states(ref_obj, rng, n):
    """Times over [-0.2, t_f + 0.5] s and plant states around the motor reference with
    |e1| log-uniform in [1e-10, 2] rad (both branches of f(e1) and of every sig)."""
    t = rng.uniform(-0.2, ref_obj.t_f + 0.5, n)
    t[:20] = np.r_[0.0, ref_obj.t_f, np.linspace(-0.1, ref_obj.t_f + 0.1, 18)]
    sgn = lambda: rng.choice([-1.0, 1.0], n)  # noqa: E731
    e1 = sgn() * 10.0 ** rng.uniform(-10, math.log10(2.0), n)
    e2 = sgn() * 10.0 ** rng.uniform(-10, 1, n)
    e1[:5] = 0.0
    e2[5:8] = 0.0
    return t, e1, e2, rng.uniform(-0.2, 0.2, n), rng.uniform(-3.0, 3.0, n), \
        rng.uniform(-5.0, 5.0, n)


def _python_reference(ref, model, ff, t):
    if isinstance(ref, ArmMotorReference):
        return ref.evaluate(t, 2)[..., 0]
    r = ref.evaluate(t, 2)
    return FlexibleJoint(model).static_motor_reference(r) if ff == "static" else r


def _rel(c, p, floor):
    return np.abs(c - p) / np.maximum(np.abs(p), floor)


@pytest.mark.slow
@needs_cc
@pytest.mark.parametrize("name", list(CASES))
def test_c_law_equals_python_law_on_random_states(compiled, name):
    lib, law, ctrl, ref, model, ff = compiled(name)
    rng = np.random.default_rng(27)
    t, e1, e2, defl, qd, z = _random_states(ref, rng, N_RANDOM)
    r = _python_reference(ref, model, ff, t)
    theta = r[0] - e1
    thetad = r[1] - e2
    x = np.stack([theta - defl, qd, theta, thetad], axis=-1)
    zz = z[:, None] if ctrl.n_states else None
    if isinstance(ctrl, MotorPDFeedforward):   # the feed-forward torque depends on t
        o = ctrl.evaluate_state(t, x, r[..., None], model=model)   # one call, t per state
        pu = o.u[:, 0]
        ps = np.zeros(N_RANDOM)
        pzd = np.zeros(N_RANDOM)
    else:
        # the law does not depend on t itself: one vectorised call with per-state references
        o = ctrl.evaluate_state(0.0, x, r, zz, model=model)
        pu, ps = o.u, o.s
        pzd = o.z_dot[:, 0] if ctrl.n_states else np.zeros(N_RANDOM)
    # ż = q1 sig(e1)^α1 + q2 sig(e2)^α2 cancels: relative to the size of its two terms
    zscale = (ctrl.q1 * np.abs(e1) ** ctrl.alpha1 + ctrl.q2 * np.abs(e2) ** ctrl.alpha2
              if ctrl.n_states else 0.0)
    _K, B = model.motor_model() if hasattr(model, "motor_model") else \
        FlexibleJoint(model).motor_model()
    ptau = -B[0] * pu
    outs = [lib.evaluate(t[i], x[i], z[i] if ctrl.n_states else 0.0) for i in range(N_RANDOM)]
    cu, ctau, cs, czd = (np.array([getattr(o, k)[0] for o in outs])
                         for k in ("u", "tau", "s", "z_dot"))
    cref = np.array([o.ref[:] for o in outs]).T
    errs = {"u": _rel(cu, pu, _FLOOR["u"]), "tau": _rel(ctau, ptau, _FLOOR["tau"]),
            "s": _rel(cs, ps, _FLOOR["s"]),
            "z_dot": _rel(czd, pzd, np.maximum(zscale, _FLOOR["z_dot"])),
            "ref": _rel(cref, r, 1e-12)}
    worst = {k: float(v.max()) for k, v in errs.items()}
    print(f"{name}: max relative error {worst}")
    assert all(v <= RTOL for v in worst.values()), worst
    assert np.all(np.isfinite(cu))


@needs_cc
@pytest.mark.parametrize("name", ["fixed-time", "pd-feedforward"])
def test_random_state_check_can_fail(compiled, tmp_path, name):
    """The comparison sees a perturbed gain (a law that is not the Python one fails)."""
    lib, law, ctrl, ref, model, ff = compiled(name)
    if name == "fixed-time":
        other = export_c(_fixed_time(alpha_s=0.1 * (1 + 1e-9)), ref, model, sample_time=T)
    else:
        c2 = MotorPDFeedforward.for_arm(model, ref, stiffness_ratio=10.0 * (1 + 1e-9))
        other = export_c(c2, ref, model, sample_time=T)
    lib2 = CLib(_build(other, tmp_path / "other"))
    x = np.array([0.01, 0.0, 0.02, 0.3])
    a, b = lib.evaluate(1.0, x).u[0], lib2.evaluate(1.0, x).u[0]
    assert a != b and abs(a - b) / abs(a) > RTOL
    py = ctrl.evaluate_state(1.0, x, _python_reference(ref, model, ff, np.array(1.0)),
                             model=model)
    assert a == pytest.approx(float(np.squeeze(py.u)), rel=RTOL, abs=0.0)


@needs_cc
@pytest.mark.parametrize("name", ["finite-time", "finite-time-cubic-static"])
def test_step_advances_z_as_the_sampled_loop(compiled, name):
    """``step`` returns the torque at ``z_k`` and leaves ``z_{k+1} = z_k + T ż(t_k)``."""
    lib, law, ctrl, ref, model, ff = compiled(name)
    st = lib.new_state()
    x = np.array([0.05, 0.1, 0.07, -0.2])
    z = 0.0
    for k in range(5):
        t = k * T
        r = _python_reference(ref, model, ff, np.array(t))
        o = ctrl.evaluate_state(t, x, r, np.array([z]), model=model)
        tau = lib.step(st, x, t)
        assert tau == pytest.approx(-P.J_m * float(o.u), rel=1e-13)
        z = z + T * float(o.z_dot[0])
        assert st.z[0] == pytest.approx(z, rel=1e-13, abs=1e-18)
        assert st.k == k + 1


@needs_cc
def test_plan_holds_after_t_f_and_before_0(compiled):
    lib, *_ = compiled("fixed-time")
    assert np.array_equal(lib.reference(PLAN.t_f + 1.0), [PLAN.end, 0.0, 0.0])
    assert np.array_equal(lib.reference(-1.0), [PLAN.start, 0.0, 0.0])
    r = PLAN.evaluate(np.array(1.3), 2)
    np.testing.assert_allclose(lib.reference(1.3), r, rtol=1e-14)


# ------------------------------------------------------------------------- closed loop
class _MotorRef(Trajectory):
    """A one-joint ArmMotorReference as a single-joint Trajectory (what ``simulate`` takes
    for n = 1); it is constant outside [0, t_f] like the plan it comes from."""

    max_order = 2

    def __init__(self, mref):
        self.mref = mref

    @property
    def t_f(self):
        return self.mref.t_f

    @property
    def start(self):
        return float(self.mref.evaluate(np.array(0.0), 0)[0, 0])

    @property
    def end(self):
        return float(self.mref.evaluate(np.array(self.mref.t_f), 0)[0, 0])

    def _evaluate_impl(self, t, order):
        return self.mref.evaluate(t, order)[..., 0]


def _sim_reference(ref):
    return _MotorRef(ref) if isinstance(ref, ArmMotorReference) else ref


def _with_period(ctrl, period):
    """The controller sampled at ``period`` (``with_sample_time`` where controllers carry their
    sample time; before that the sampled backend's ``dt`` is the period)."""
    return ctrl.with_sample_time(period) if hasattr(ctrl, "with_sample_time") else ctrl


def _python_sampled(model, ctrl, ref, **kw):
    """The Python sampled loop (rk4-zoh) of the same law (pd-feedforward on the one-joint arm
    too: one run, no batch axis)."""
    ctrl = _with_period(ctrl, kw["dt"])
    return simulate(model, ctrl, _sim_reference(ref), **kw)


def _metrics(res, tf):
    from flexjoint.analysis.metrics import tracking_metrics

    m = tracking_metrics(res, tf)
    return {k: m[k] for k in ("convergence_time_s", "reaching_time_s", "peak_control_input",
                              "peak_motor_torque_Nm", "residual_vibration_mean_rad",
                              "residual_vibration_amplitude_rad", "chattering_index", "iae")}


def _assert_metrics_equal(c, py):
    for k, v in py.items():
        if k in ("convergence_time_s", "reaching_time_s") or v is None:
            assert c[k] == v, (k, c[k], v)
        else:
            assert c[k] == pytest.approx(v, rel=1e-9, abs=1e-12), (k, c[k], v)


class _CInTheLoop(Controller):
    """A Controller whose law is the compiled C ``step`` (called once per sample by the
    sampled backend; the C struct holds the internal states). The plant state is rebuilt
    from ``(e1, e2, φ)`` and the C reference; the post-run evaluation at the saved states
    (array ``t``) returns the values recorded during the run."""

    n_states = 0
    name = "c-law"

    def __init__(self, lib, K, J_m, sample_time):
        self.lib, self.K, self.J_m = lib, K, J_m
        self.sample_time = sample_time
        self.st = lib.new_state()
        self.u, self.s = [], []

    def gains(self):
        return {}

    def _state(self, t, e1, e2, phi):
        r = self.lib.reference(t)
        theta = r[0] - float(e1)
        thetad = r[1] - float(e2)
        q = theta - (float(phi) - r[2]) / (self.K / self.J_m)
        return (q, 0.0, theta, thetad)                  # q̇ enters none of the laws

    def _law(self, t, e1, e2, phi, z):
        if np.ndim(t) > 0:                              # the driver's post-run signals
            # the last saved state was never stepped: evaluate the law there
            o = self.lib.evaluate(t[-1], self._state(t[-1], e1[-1, 0], e2[-1, 0],
                                                     phi[-1, 0]), self.st.z[0])
            u = np.array([*self.u, o.u[0]])[:, None]
            s = np.array([*self.s, o.s[0]])[:, None]
            return u, np.zeros((*u.shape, 0)), {"s": s}
        x = self._state(t, e1, e2, phi)
        o = self.lib.evaluate(t, x, self.st.z[0])
        tau = self.lib.step(self.st, x, t)
        assert tau == o.tau[0]
        self.u.append(o.u[0])
        self.s.append(o.s[0])
        return o.u[0], np.zeros(0), {"s": o.s[0]}


@pytest.mark.slow
@needs_cc
@pytest.mark.parametrize("name", ["fixed-time", "finite-time",
                                  pytest.param("pd-feedforward", marks=pytest.mark.slow)])
def test_closed_loop_with_the_c_law_equals_python_sampled_loop(compiled, name):
    lib, law, ctrl, ref, model, ff = compiled(name)
    K, Jm = P.K, P.J_m
    kw = dict(t_span=(0.0, 6.0), dt=T, solver="rk4-zoh", save_every=1)
    if ff != "none":
        kw["feedforward"] = ff
    py = _python_sampled(model, ctrl, ref, **kw)
    cl = simulate(model, _CInTheLoop(lib, K, Jm, T), _sim_reference(ref), **kw)
    tf = ref.t_f
    mp, mc = _metrics(py, tf), _metrics(cl, tf)
    print(f"{name}: python {mp}\n      C {mc}")
    if name != "pd-feedforward":   # the motor PD from rest at 0 leaves the link ringing
        assert mp["convergence_time_s"] is not None
    _assert_metrics_equal(mc, mp)


# ------------------------------------------------------------------------- main.c
def _parse(stdout: str) -> dict:
    out = {}
    for line in stdout.splitlines():
        k, _, v = line.partition(" = ")
        out[k] = None if v == "never" else v
    return out


@pytest.mark.slow
@needs_cc
@pytest.mark.parametrize("controller, period", [
    ("fixed-time", T), ("finite-time", T), ("finite-time", 1e-3),
    pytest.param("pd-feedforward", T, marks=pytest.mark.slow)])
def test_example_main_c_matches_python_sampled_simulation(tmp_path, run_cli, controller,
                                                          period):
    law_dir = tmp_path / "law"
    rc, out, err = run_cli("export-c", "--controller", controller, "--out", str(law_dir),
                           "--no-benchmark", "--sample-time", str(period))
    assert rc == 0, err
    try:
        exe = compile_c([ROOT / "examples" / "digital" / "main.c", law_dir / "fj_law.c"],
                        tmp_path / "fj_demo", cc=CC, extra=("-I", str(law_dir)))
    except CompileError as exc:
        pytest.fail(f"examples/digital/main.c does not compile: {exc.first_error}")
    proc = subprocess.run([str(exe), "6", "1e-3"], capture_output=True, text=True, check=True,
                          timeout=60)
    got = _parse(proc.stdout)
    ctrl, ref, model, ff = {"fixed-time": CASES["fixed-time"],
                            "finite-time": CASES["finite-time"],
                            "pd-feedforward": CASES["pd-feedforward"]}[controller]()
    res = _python_sampled(model, ctrl, ref, t_span=(0.0, 6.0), dt=period, solver="rk4-zoh",
                          save_every=1)
    mp = _metrics(res, ref.t_f)
    mc = {k: None if got[k] is None else float(got[k]) for k in mp}
    print(f"{controller}: main.c {mc}\n   python {mp}")
    assert int(got["samples"]) == res.t.size
    _assert_metrics_equal(mc, mp)
    final = np.array([float(v) for v in got["final_state"].split()])
    np.testing.assert_allclose(final, res.x[-1, :4], rtol=1e-9, atol=1e-12)


# ------------------------------------------------------------------------- CLI and bad input
@needs_cc
def test_cli_writes_files_and_reports_timing(tmp_path, run_cli):
    rc, out, err = run_cli("export-c", "--controller", "finite-time", "--out",
                           str(tmp_path / "o"), "--json")
    assert rc == 0, err
    data = json.loads(out)
    names = sorted(Path(f).name for f in data["files"])
    assert names == ["export.json", "fj_law.c", "fj_law.h", "fj_timing.c"]
    timing = data["step_timing"]
    assert timing["calls"] == 1_000_000
    assert timing["median_ns"] > 0.0
    assert timing["fraction_of_sample_period"] == pytest.approx(
        timing["median_ns"] * 1e-9 / 5e-4)
    src = (tmp_path / "o" / "fj_law.c").read_text()
    includes = [ln for ln in src.splitlines() if ln.startswith("#include")]
    assert includes == ["#include <math.h>", '#include "fj_law.h"']
    assert "malloc" not in src and "static double fj_state" not in src


@needs_cc
def test_generated_c_is_warning_free_c99(tmp_path):
    for name in CASES:
        ctrl, ref, model, ff = CASES[name]()
        law = export_c(ctrl, ref, model, sample_time=T, feedforward=ff)
        for fname, text in law.files().items():
            (tmp_path / fname).write_text(text)
        proc = subprocess.run([CC, "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror",
                               "-c", str(tmp_path / law.source_name), "-o",
                               str(tmp_path / "x.o")], capture_output=True, text=True)
        assert proc.returncode == 0, f"{name}: {proc.stderr.splitlines()[:1]}"


@needs_cc
def test_compile_error_shows_the_first_error_line(tmp_path):
    bad = tmp_path / "bad.c"
    bad.write_text("int f(void) { return undefined_name; }\n")
    with pytest.raises(CompileError) as info:
        compile_c([bad], tmp_path / "bad.o", extra=("-c",))
    assert "undefined_name" in info.value.first_error
    assert "error" in info.value.first_error


def test_export_into_non_empty_folder_needs_force(tmp_path, run_cli):
    (tmp_path / "keep.txt").write_text("x")
    rc, out, err = run_cli("export-c", "--out", str(tmp_path), "--no-benchmark")
    assert rc == 2 and err.count("\n") == 1
    assert "not empty" in err and "--force" in err
    rc, out, err = run_cli("export-c", "--out", str(tmp_path), "--no-benchmark", "--force")
    assert rc == 0, err
    assert (tmp_path / "fj_law.c").is_file() and (tmp_path / "keep.txt").is_file()


def test_export_into_non_writable_folder(tmp_path, run_cli):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    rc, out, err = run_cli("export-c", "--out", str(blocker / "sub"), "--no-benchmark")
    assert rc == 2 and err.count("\n") == 1 and "cannot be created" in err
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        import os

        if os.access(ro, os.W_OK):
            pytest.skip("running with privileges that ignore folder permissions")
        rc, out, err = run_cli("export-c", "--out", str(ro), "--no-benchmark")
        assert rc == 2 and err.count("\n") == 1 and "not writable" in err
    finally:
        ro.chmod(0o755)


@pytest.mark.parametrize("argv, text", [
    (["--controller", "bang-bang"], "invalid choice: 'bang-bang'"),
    (["--alpha", "1.5"], "--alpha: must lie in (0.0, 1.0), got '1.5'"),
    (["--Ts", "0.2"], "--Ts must be > --Te"),     # the options' names, not the library's
    (["--controller", "finite-time", "--q1", "-3"], "q1"),
    (["--controller", "finite-time", "--alpha", "0.5"], "--alpha is a fixed-time option"),
    (["--controller", "pd-feedforward", "--zeta", "0"], "zeta"),
    (["--tf", "0.5", "--sample-time", "0.8"], "not shorter than the move"),
    (["--sample-time", "3"], "--sample-time: must lie in [0.0, 1.0] s"),
    (["--sample-time=-1e-3"], "--sample-time: must lie in"),
    (["--K", "1e-6"], "--K: must lie in (1e-06, "),
    (["--eps6=-1001"], "--eps6: must lie in [-1000.0, 1000.0]"),
    (["--tf", "0"], "--tf: must lie in [0.001, 10000.0] s"),
    (["--prefix", "9x"], "prefix must be a C identifier"),
])
def test_cli_bad_input_is_one_line_exit_2(tmp_path, run_cli, argv, text):
    rc, out, err = run_cli("export-c", *argv, "--out", str(tmp_path / "o"), "--no-benchmark")
    assert rc == 2
    assert err.count("\n") == 1, err
    assert text in err
    assert not (tmp_path / "o").exists()


def test_library_bad_input():
    with pytest.raises(InvalidParameterError, match="sample_time must be > 0"):
        export_c(FiniteTimeNTSMC(), PLAN, P, sample_time=0.0)
    with pytest.raises(InvalidParameterError, match="prefix must be a C identifier"):
        export_c(FiniteTimeNTSMC(), PLAN, P, sample_time=T, prefix="_x")
    with pytest.raises(InvalidParameterError, match="feedforward must be one of"):
        export_c(FiniteTimeNTSMC(), PLAN, P, sample_time=T, feedforward="measured")
    with pytest.raises(InvalidParameterError, match="single joint"):
        export_c(FiniteTimeNTSMC(), PLAN, ElasticJointArm.from_robot("planar2"), sample_time=T)
    with pytest.raises(InvalidParameterError, match="controller must be one of"):
        export_c(object(), PLAN, P, sample_time=T)


def test_sample_period_comes_from_the_controller_when_it_has_one():
    ctrl = FiniteTimeNTSMC()
    object.__setattr__(ctrl, "sample_time", 1e-3)   # the attribute sampled controllers carry
    law = export_c(ctrl, PLAN, P)
    assert (law.sample_time, law.sample_time_source) == (1e-3, "controller.sample_time")
    assert "#define FJ_SAMPLE_TIME 0.001 " in law.header
    law = export_c(ctrl, PLAN, P, sample_time=2e-4)     # an explicit period wins
    assert (law.sample_time, law.sample_time_source) == (2e-4, "explicit")
    object.__setattr__(ctrl, "sample_time", 0.0)    # continuous: the period must be given
    with pytest.raises(InvalidParameterError, match="sample_time is required"):
        export_c(ctrl, PLAN, P)
