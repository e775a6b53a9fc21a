"""The exported C observer (codegen/c_observer.py) against the simulation kernel's estimate:
compiled with the system cc, loaded with ctypes, fed the quantised motor angles and applied
torques of a digital simulation; skipped where no C compiler exists."""

from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest

from flexjoint import simulate
from flexjoint.cli.export import compile_c, find_compiler
from flexjoint.codegen import export_c
from flexjoint.codegen.c_observer import export_observer_c
from flexjoint.control.interface import DigitalInterface
from flexjoint.control.observer import LuenbergerObserver, NonlinearObserver
from flexjoint.errors import InvalidParameterError
from flexjoint.experiments.section42 import paper_fixed_time, paper_reference
from flexjoint.models.friction import JointFriction, with_friction
from flexjoint.models.params import JointParams

CC = find_compiler()
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler (cc or $CC) on this machine: "
                              "the C export is not compiled")
P = JointParams.paper()
REF = paper_reference(5.0)


class Meas(ctypes.Structure):
    _fields_ = [("q", ctypes.c_double * 1), ("qd", ctypes.c_double * 1),
                ("theta", ctypes.c_double * 1), ("thetad", ctypes.c_double * 1)]


class Obs(ctypes.Structure):
    _fields_ = [("x", ctypes.c_double * 4), ("k", ctypes.c_ulong)]


class State(ctypes.Structure):
    _fields_ = [("z", ctypes.c_double * 1), ("k", ctypes.c_ulong)]


def _lib(tmp_path, law, obs):
    for name, text in {**law.files(), **obs.files()}.items():
        (tmp_path / name).write_text(text)
    so = compile_c([tmp_path / law.source_name, tmp_path / obs.source_name],
                   tmp_path / "libfjobs.so", shared=True, cc=CC, extra=("-I", str(tmp_path)))
    lib = ctypes.CDLL(str(so))
    lib.fj_observer_init.argtypes = [ctypes.POINTER(Obs)]
    lib.fj_observer_update.argtypes = [ctypes.POINTER(Obs), ctypes.c_double, ctypes.c_double,
                                       ctypes.POINTER(Meas)]
    lib.fj_init.argtypes = [ctypes.POINTER(State)]
    lib.fj_step.argtypes = [ctypes.POINTER(State), ctypes.POINTER(Meas), ctypes.c_double,
                            ctypes.POINTER(ctypes.c_double)]
    return lib


@needs_cc
@pytest.mark.parametrize("spec", [LuenbergerObserver(), NonlinearObserver(scale=5.0)])
def test_c_observer_and_law_equal_the_simulated_loop(tmp_path, spec):
    T = 5e-4
    counts = 2 ** 14
    law_py = paper_fixed_time(1.0).with_sample_time(T)
    iface = DigitalInterface(motor_counts=counts, sensing="motor+observer", observer=spec)
    plant = with_friction(P, JointFriction(viscous=0.5, coulomb=2.0, static=3.0))
    r = simulate(plant, law_py.with_interface(iface), REF, (0.0, 2.0), model=P)
    assert r.metadata["integrator"] == "digital"
    law = export_c(law_py, REF, P)
    obs = export_observer_c(spec, P, r.metadata["sample_time_s"],
                            substeps=r.metadata["substeps"])
    lib = _lib(tmp_path, law, obs)
    d = 2 * math.pi / counts
    theta_q = d * np.floor(r.x[:, 2] / d + 0.5)          # the encoder reading (nearest count)
    o, st, m = Obs(), State(), Meas()
    tau = (ctypes.c_double * 1)()
    lib.fj_observer_init(ctypes.byref(o))
    lib.fj_init(ctypes.byref(st))
    est, taus = [], []
    for k in range(r.t.size):
        applied = r.tau[k - 1] if k else 0.0
        lib.fj_observer_update(ctypes.byref(o), float(theta_q[k]), float(applied),
                               ctypes.byref(m))
        est.append((m.q[0], m.theta[0], m.thetad[0]))
        lib.fj_step(ctypes.byref(st), ctypes.byref(m), float(r.t[k]), tau)
        taus.append(tau[0])
    est = np.array(est)
    sim = np.stack([r.signals["q_hat"], r.signals["theta_hat"], r.signals["theta_dot_hat"]],
                   axis=-1)
    scale = np.abs(sim).max(axis=0)
    assert np.all(np.abs(est - sim).max(axis=0) <= 1e-12 * scale), np.abs(est - sim).max(0)
    # the C law at the C estimate is the torque the simulated drive applied (no delay/limits)
    taus = np.array(taus)
    assert np.abs(taus - r.tau).max() <= 1e-10 * np.abs(r.tau).max()
    assert "poles" in obs.header and obs.design.decay_rate > 0


def test_export_observer_bad_input():
    with pytest.raises(InvalidParameterError, match="observer"):
        export_observer_c("luenberger", P, 5e-4)
    with pytest.raises(InvalidParameterError, match="sample_time"):
        export_observer_c(NonlinearObserver(), P, -1.0)
    with pytest.raises(InvalidParameterError, match="substeps"):
        export_observer_c(NonlinearObserver(), P, 5e-4, substeps=0)
    from flexjoint.models.arm import ElasticJointArm

    with pytest.raises(InvalidParameterError, match="arm LuenbergerObserver is not exported"):
        export_observer_c(LuenbergerObserver(), ElasticJointArm.from_robot("planar2"), 5e-4)


@needs_cc
def test_observer_timing_harness_runs_and_reports_both_times(tmp_path):
    """The observer's timing harness compiles with the law and prints the update's and the
    whole sample's (update + step) medians (what export-c reports; no timed assertion)."""
    from flexjoint.cli.export import measure_observer_time
    from flexjoint.codegen.c_observer import observer_timing_harness_c

    law = export_c(paper_fixed_time(1.0).with_sample_time(5e-4), REF, P)
    for spec in (LuenbergerObserver(), NonlinearObserver()):
        obs = export_observer_c(spec, P, 5e-4)
        t = measure_observer_time(law, obs, calls=20_000)
        assert t["calls"] == 20_000
        assert 0.0 < t["min_ns"] <= t["median_ns"] and t["sample_median_ns"] > 0.0
    with pytest.raises(InvalidParameterError, match="multiple of batch"):
        observer_timing_harness_c(law, obs, calls=1500)


@needs_cc
def test_cli_export_c_writes_the_observer_that_compiles(tmp_path):
    import json
    import subprocess
    import sys

    out = tmp_path / "law"
    p = subprocess.run([sys.executable, "-m", "flexjoint", "export-c", "--out", str(out),
                        "--observer", "nonlinear", "--no-benchmark", "--json"],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    info = json.loads(p.stdout)
    assert info["observer"]["kind"] == "nonlinear" and len(info["observer"]["gain_M"]) == 4
    compile_c([out / "fj_law.c", out / "fj_observer.c"], tmp_path / "o.so", shared=True,
              cc=CC, extra=("-I", str(out)))
    q = subprocess.run([sys.executable, "-m", "flexjoint", "export-c", "--out",
                        str(tmp_path / "pd"), "--controller", "pd-feedforward", "--observer",
                        "luenberger", "--no-benchmark"], capture_output=True, text=True,
                       timeout=300)
    assert q.returncode == 2 and len(q.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "pd").exists()
