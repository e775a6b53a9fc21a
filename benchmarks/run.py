"""flexjoint performance benchmark: flexjoint vs its peers, side by side, in one process.

Usage::

    python benchmarks/run.py [--json out.json] [--cases a,b,...] [--repeats N] [--quick]

Cases: ``default_fixed_time`` (the plain ``simulate(...)`` call, 5 rounds, ratio min/median/
max; beside it the call with ``u``/``e1`` read and the tuned call ``TUNED_KW``; issue 13),
``track_cli`` (``flexjoint track`` defaults), ``single_fixed_time`` (tuned),
``single_finite_time``, ``batch_1000``, ``pso_closed_form``, ``reproduce``; the study cases of
issue 13 (``montecarlo_1000``, ``montecarlo_100000``, ``dask_100000``, ``study_diy_10000``,
not in the default list: minutes each) call ``benchmarks/studies.py``. Every case reports
``flexjoint_s`` (median of warm repeats, JIT compile/cache-load time reported separately),
``<peer>_s``, ``ratio_<peer>`` (peer time / flexjoint time) and ``max_abs_error_rad``
(flexjoint's e1 vs a tight reference).
Peers: scipy ``solve_ivp`` LSODA with a plain-Python (``math``) right-hand side, python-control
``nlsys`` + ``input_output_response`` (same solver settings), a Python loop over solve_ivp,
``pyswarms.single.GlobalBestPSO`` (linear inertia 0.8 -> 0.4 via its ``lin_variation``
options handler) and a PSO whose fitness simulates each particle's link response
(the paper's Simulink-in-the-loop approach). Peers need the ``bench`` extra.

The JSON holds one object per case plus two underscore-prefixed entries: ``_machine``
(CPU, core count, load average, versions) and ``_jit_compile_s`` (cold numba compile times
measured in a separate process with an empty cache). ``--markdown FILE`` writes the table
with the target verdicts; ``--from-json FILE`` re-prints the table of an earlier run.

Timings depend on the load of the machine: run it on an idle machine for final numbers.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
import warnings

import numpy as np

warnings.simplefilter("ignore")  # the paper's xi = 0.55 triggers a DoubtfulSettingWarning

import flexjoint  # noqa: E402
from flexjoint import FiniteTimeNTSMC, FixedTimeNTSMC, JointParams  # noqa: E402
from flexjoint.studies.sampling import sample_parameters  # noqa: E402
from flexjoint.trajectories import HOTP  # noqa: E402

# ------------------------------------------------------------------------ the scenario
P = JointParams.paper()
ETA0, ETAF = math.radians(15.0), math.radians(45.0)
EPS6, TF = 4.2146e-3, 2.928
T_END = 5.0
REF = HOTP(EPS6, TF, ETA0, ETAF)
T_EVAL = np.linspace(0.0, T_END, 501)
FIXED = FixedTimeNTSMC(alpha=0.6, xi=0.55, T_e=0.3, T_s=1.0, alpha_s=0.1)
FINITE = FiniteTimeNTSMC()
# the continuous loop (sample_time = 0) of the cases below that compare with continuous peers
FIXED_C = FIXED.with_sample_time(0.0)
FINITE_C = FINITE.with_sample_time(0.0)
DT_OUT = float(T_EVAL[1] - T_EVAL[0])        # the adaptive runs' output grid (= T_EVAL)
PEER_RTOL, PEER_ATOL = 1e-8, 1e-12
# flexjoint's own solvers and tolerances (e1 within 1e-8 rad of the tight reference):
# * batch: dopri-compiled at rtol 2e-9, robust on every plant (2.6e-9 worst of 100 sampled
#   plants);
# * single (the nominal scenario): dop853-compiled at rtol 5e-9 (2.6e-10 on this run, measured
#   below), ~25 % faster. It is not used for the batch: when a step straddles a zero crossing
#   of s (sig(s)^0.9 is not Lipschitz there) its error estimate and dense output can fail
#   (2.9e-8 on 1 of 100 sampled plants even at rtol 1e-9). The dopri time is reported too.
FJ_METHOD, FJ_RTOL, FJ_ATOL = "dopri-compiled", 2e-9, 2e-11
SINGLE_METHOD, SINGLE_RTOL, SINGLE_ATOL = "dop853-compiled", 5e-9, 5e-11
FINITE_DT = 1e-4          # RK4 step giving e1 within 1e-6 rad of the tight reference


def timeit(fn, repeats: int, *, warm: int = 1) -> float:
    """Median wall time of ``repeats`` calls after ``warm`` untimed calls [s]."""
    for _ in range(warm):
        fn()
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


# ------------------------------------------------------------------------ plain-Python peers
def make_rhs(kind: str, p: JointParams = P, ref: HOTP = REF):
    """Plain-Python (math module) closed-loop RHS, the fair fast-Python peer implementation
    (:func:`flexjoint.testing.plain_closed_loop`)."""
    from flexjoint.testing import plain_closed_loop

    return plain_closed_loop(p, FIXED if kind == "fixed" else FINITE, ref)


def e1_of(reference, t, theta):
    return np.array([reference(tt)[0] for tt in t]) - theta


def scipy_run(kind, method, rtol, atol, *, p=P, x0=None, t_eval=T_EVAL, split=False):
    from scipy.integrate import solve_ivp

    rhs, reference = make_rhs(kind, p)
    n = 4 if kind == "fixed" else 5
    y0 = np.zeros(n) if x0 is None else np.asarray(x0, float)
    if not split:
        sol = solve_ivp(rhs, (0.0, T_END), y0, method=method, rtol=rtol, atol=atol,
                        t_eval=t_eval)
        return e1_of(reference, sol.t, sol.y[2]), sol
    # tight reference: integrate exactly up to the jerk jump at t_f, then restart
    a = solve_ivp(rhs, (0.0, TF), y0, method=method, rtol=rtol, atol=atol, dense_output=True)
    b = solve_ivp(rhs, (TF, T_END), a.y[:, -1], method=method, rtol=rtol, atol=atol,
                  dense_output=True)
    y = np.where(t_eval <= TF, a.sol(np.minimum(t_eval, TF)), b.sol(np.maximum(t_eval, TF)))
    return e1_of(reference, t_eval, y[2]), None


def sampled_peer(ts: float, rtol: float, atol: float):
    """The default sampled loop (fixed-time law at every ``ts``, zero-order hold) the way a
    scipy user writes it: the law evaluated at each sample instant, ``solve_ivp`` (DOP853)
    integrating the plant with the held torque up to the next. Returns ``(t_k, e1_k)``."""
    from scipy.integrate import solve_ivp

    rhs, reference = make_rhs("fixed")
    K, J_m, J_l, Mgl = P.K, P.J_m, P.J_l, P.Mgl
    n = int(round(T_END / ts))
    y = np.zeros(4)
    t_k = np.arange(n + 1) * ts
    e1 = np.empty(n + 1)
    for k in range(n + 1):
        e1[k] = reference(t_k[k])[0] - y[2]
        if k == n:
            break
        d = rhs(t_k[k], y)
        tau = J_m * d[3] + K * (y[2] - y[0])           # the law's torque at the sample

        def plant(t, x, tau=tau):
            sp = K * (x[2] - x[0])
            return [x[1], (sp - Mgl * math.sin(x[0])) / J_l, x[3], (tau - sp) / J_m]

        y = solve_ivp(plant, (t_k[k], t_k[k + 1]), y, method="DOP853", rtol=rtol,
                      atol=atol).y[:, -1]
    return t_k, e1


def fj_fixed():
    return flexjoint.simulate(P, FIXED_C, REF, (0.0, T_END), dt=DT_OUT, rtol=SINGLE_RTOL,
                              atol=SINGLE_ATOL, solver=SINGLE_METHOD)


def fj_fixed_dopri():
    return flexjoint.simulate(P, FIXED_C, REF, (0.0, T_END), dt=DT_OUT, rtol=FJ_RTOL,
                              atol=FJ_ATOL, solver=FJ_METHOD)


def n_rhs(res) -> int:
    """Right-hand-side evaluations of a run (its integrator statistics)."""
    return int(res.metadata["integrator_stats"]["n_rhs_evaluations"])


# ------------------------------------------------------------------------ cases
def case_single_fixed_time(repeats: int) -> dict:
    t = time.perf_counter()
    fj_fixed()
    first = time.perf_counter() - t
    fj_s = timeit(fj_fixed, repeats * 5)
    res = fj_fixed()
    e1_ref, _ = scipy_run("fixed", "DOP853", 1e-12, 1e-14, split=True)
    fj_fixed_dopri()
    err = float(np.abs(res.e1 - e1_ref).max())
    lsoda_s = timeit(lambda: scipy_run("fixed", "LSODA", PEER_RTOL, PEER_ATOL), repeats)
    e1_ls, sol = scipy_run("fixed", "LSODA", PEER_RTOL, PEER_ATOL)
    fjd_s = timeit(fj_fixed_dopri, repeats * 5)
    resd = fj_fixed_dopri()
    out = {"flexjoint_s": fj_s, "flexjoint_first_call_s": first,
           "flexjoint_n_rhs": n_rhs(res), "flexjoint_method": SINGLE_METHOD,
           "flexjoint_rtol": SINGLE_RTOL, "flexjoint_atol": SINGLE_ATOL,
           "flexjoint_dopri_s": fjd_s, "flexjoint_dopri_rtol": FJ_RTOL,
           "flexjoint_dopri_max_abs_error_rad": float(np.abs(resd.e1 - e1_ref).max()),
           "scipy_lsoda_s": lsoda_s,
           "ratio_scipy_lsoda": lsoda_s / fj_s, "ratio_scipy_lsoda_dopri": lsoda_s / fjd_s,
           "scipy_lsoda_nfev": int(sol.nfev),
           "scipy_lsoda_max_abs_error_rad": float(np.abs(e1_ls - e1_ref).max()),
           "max_abs_error_rad": err,
           "reference": "solve_ivp DOP853 rtol=1e-12 atol=1e-14, restarted at t_f"}
    try:
        import control as ct

        rhs, reference = make_rhs("fixed")

        def upd(t, x, u, params):
            return rhs(t, x)

        sysn = ct.nlsys(upd, None, inputs=0, outputs=4, states=4, name="fjm")

        def pc():
            return ct.input_output_response(
                sysn, T_EVAL, 0, X0=np.zeros(4), solve_ivp_method="LSODA",
                solve_ivp_kwargs={"rtol": PEER_RTOL, "atol": PEER_ATOL})

        pc_s = timeit(pc, repeats)
        r = pc()
        out.update({"python_control_s": pc_s, "ratio_python_control": pc_s / fj_s,
                    "ratio_python_control_dopri": pc_s / fjd_s,
                    "python_control_max_abs_error_rad": float(
                        np.abs(e1_of(reference, T_EVAL, r.states[2]) - e1_ref).max())})
    except ImportError:
        out["python_control_note"] = "python-control not installed (pip install .[bench])"
    return out


#: the tuned single call beside the default one: the default's integrator, saved on the
#: peers' 501-point grid (10 ms) instead of the default 1 ms grid
TUNED_KW = {"solver": "dop853-compiled", "rtol": 5e-8, "atol": 5e-10, "dt": 0.01,
            "options": {"error_norm": "rms5"}}


def case_default_fixed_time(repeats: int, rounds: int = 5) -> dict:
    """What a user gets: ``flexjoint.simulate(P, FixedTimeNTSMC(), plan, (0, 5))`` with no
    solver argument (issue 13), against LSODA and python-control, in ``rounds`` repeated
    rounds (each: ``repeats`` interleaved blocks of 10 calls of each flexjoint variant and
    one call of each peer; medians over the round); the ratio's
    min / median / max over the rounds are reported. Beside it: the same call with the
    derived histories read (``u`` and ``e1``, computed lazily on first access), and the
    tuned call :data:`TUNED_KW` (the peers' output grid)."""
    def fj():
        return flexjoint.simulate(P, FIXED, REF, (0.0, T_END))

    def fj_read():
        r = fj()
        return r.u, r.e1

    def fj_tuned():      # the continuous loop (the peers LSODA/python-control integrate it)
        return flexjoint.simulate(P, FIXED_C, REF, (0.0, T_END), **TUNED_KW)

    t = time.perf_counter()
    res = fj()
    first = time.perf_counter() - t
    tuned = fj_tuned()
    grid = np.linspace(0.0, T_END, 501)
    idx = np.searchsorted(res.t, grid)
    assert np.allclose(res.t[idx], grid, rtol=0, atol=1e-12)
    assert np.allclose(tuned.t, grid, rtol=0, atol=1e-12)
    e1_ref, _ = scipy_run("fixed", "DOP853", 1e-12, 1e-14, split=True, t_eval=grid)
    # like with like: the default (sampled, ZOH) against scipy integrating the same sampled
    # loop between the sample instants; the continuous tuned call against the continuous peers
    ts = FIXED.sample_time
    e1_zoh_ref = sampled_peer(ts, 1e-12, 1e-14)[1]
    k_grid = np.rint(grid / ts).astype(int)
    err = float(np.abs(res.e1[idx] - e1_zoh_ref[k_grid]).max())
    err_tuned = float(np.abs(tuned.e1 - e1_ref).max())
    t_ = time.perf_counter()
    _, e1_zoh_peer = sampled_peer(ts, PEER_RTOL, PEER_ATOL)
    zoh_peer_s = [time.perf_counter() - t_]
    zoh_peer_err = float(np.abs(e1_zoh_peer - e1_zoh_ref).max())
    e1_ls, sol_ls = scipy_run("fixed", "LSODA", PEER_RTOL, PEER_ATOL)
    pc = None
    try:
        import control as ct

        rhs, _reference = make_rhs("fixed")
        sysn = ct.nlsys(lambda t, x, u, params: rhs(t, x), None, inputs=0, outputs=4,
                        states=4, name="fjm")

        def pc():
            return ct.input_output_response(
                sysn, T_EVAL, 0, X0=np.zeros(4), solve_ivp_method="LSODA",
                solve_ivp_kwargs={"rtol": PEER_RTOL, "atol": PEER_ATOL})
    except ImportError:
        pass
    fj_times, rd_times, tu_times, ls_times, pc_times = [], [], [], [], []
    r_ls, r_pc, r_ls_tu, r_pc_tu = [], [], [], []
    def lsoda():
        return scipy_run("fixed", "LSODA", PEER_RTOL, PEER_ATOL)

    for fn in (fj, fj_read, fj_tuned, lsoda) + ((pc,) if pc is not None else ()):
        fn()                                    # warm
    for _ in range(rounds):
        # interleaved: each block runs every contender once (flexjoint 10 times), so a burst
        # of machine noise hits all of them alike instead of one contender's whole sample
        samples: dict[str, list[float]] = {"fj": [], "fr": [], "ft": [], "ls": [], "pc": []}
        for _b in range(repeats):
            for key, fn, n in (("fj", fj, 10), ("fr", fj_read, 10), ("ft", fj_tuned, 10),
                               ("ls", lsoda, 1), ("pc", pc, 1)):
                if fn is None:
                    continue
                for _i in range(n):
                    t_ = time.perf_counter()
                    fn()
                    samples[key].append(time.perf_counter() - t_)
        t_ = time.perf_counter()
        sampled_peer(ts, PEER_RTOL, PEER_ATOL)
        zoh_peer_s.append(time.perf_counter() - t_)
        f, fr, ft, ls = (statistics.median(samples[k]) for k in ("fj", "fr", "ft", "ls"))
        fj_times.append(f)
        rd_times.append(fr)
        tu_times.append(ft)
        ls_times.append(ls)
        r_ls.append(ls / f)
        r_ls_tu.append(ls / ft)
        if pc is not None:
            p_s = statistics.median(samples["pc"])
            pc_times.append(p_s)
            r_pc.append(p_s / f)
            r_pc_tu.append(p_s / ft)
    med = statistics.median
    out = {"flexjoint_s": med(fj_times), "flexjoint_first_call_s": first,
           "flexjoint_s_per_round": fj_times,
           "flexjoint_solver": res.metadata["integrator"], "flexjoint_rtol": res.metadata["rtol"],
           "flexjoint_atol": res.metadata["atol"],
           "flexjoint_error_norm": res.metadata.get("error_norm"),
           "flexjoint_n_rhs": res.metadata["integrator_stats"]["n_rhs_evaluations"],
           "flexjoint_output_points": int(res.t.size), "rounds": rounds,
           "flexjoint_with_u_e1_read_s": med(rd_times),
           "scipy_lsoda_s": med(ls_times), "scipy_lsoda_nfev": int(sol_ls.nfev),
           "scipy_lsoda_max_abs_error_rad": float(np.abs(e1_ls - e1_ref).max()),
           "ratio_scipy_lsoda": med(r_ls),
           "ratio_scipy_lsoda_min": min(r_ls), "ratio_scipy_lsoda_median": med(r_ls),
           "ratio_scipy_lsoda_max": max(r_ls),
           "ratio_scipy_lsoda_with_u_e1_read": med(ls_times) / med(rd_times),
           "max_abs_error_rad": err,
           "max_abs_error_reference": "scipy DOP853 rtol 1e-12 of the same sampled loop",
           "scipy_zoh_s": med(zoh_peer_s), "ratio_scipy_zoh": med(zoh_peer_s) / med(fj_times),
           "scipy_zoh_max_abs_error_rad": zoh_peer_err,
           "scipy_zoh_call": f"solve_ivp DOP853 rtol {PEER_RTOL} between the {ts} s samples",
           "flexjoint_tuned_s": med(tu_times), "flexjoint_tuned_call": repr(TUNED_KW),
           "flexjoint_tuned_max_abs_error_rad": err_tuned,
           "ratio_scipy_lsoda_min_tuned": min(r_ls_tu),
           "ratio_scipy_lsoda_median_tuned": med(r_ls_tu),
           "ratio_scipy_lsoda_max_tuned": max(r_ls_tu),
           "call": "flexjoint.simulate(P, FixedTimeNTSMC(), HOTP(...), (0, 5)) (defaults)"}
    if r_pc:
        out.update({"python_control_s": med(pc_times), "ratio_python_control": med(r_pc),
                    "ratio_python_control_min": min(r_pc),
                    "ratio_python_control_median": med(r_pc),
                    "ratio_python_control_max": max(r_pc),
                    "ratio_python_control_with_u_e1_read": med(pc_times) / med(rd_times),
                    "ratio_python_control_min_tuned": min(r_pc_tu),
                    "ratio_python_control_median_tuned": med(r_pc_tu),
                    "ratio_python_control_max_tuned": max(r_pc_tu)})
    return out


def case_track_cli() -> dict:
    """``flexjoint track`` with its defaults, wall time of a fresh process (warm JIT cache)."""
    cmd = [sys.executable, "-m", "flexjoint", "track", "--json"]
    subprocess.run(cmd, check=True, capture_output=True)        # warm the cache
    ts = []
    for _ in range(3):
        t = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        ts.append(time.perf_counter() - t)
    return {"flexjoint_s": statistics.median(ts), "command": " ".join(cmd[2:])}


def case_single_finite_time(repeats: int) -> dict:
    def fj():
        return flexjoint.simulate(P, FINITE_C, REF, (0.0, T_END), solver="rk4-compiled",
                                  dt=FINITE_DT, save_every=int(round(0.01 / FINITE_DT)))

    t = time.perf_counter()
    fj()
    first = time.perf_counter() - t
    fj_s = timeit(fj, repeats * 3)
    res = fj()
    tight = flexjoint.simulate(P, FINITE_C, REF, (0.0, T_END), solver="rk4-compiled",
                               dt=1e-5, save_every=1000)
    e1_ref = tight.e1
    err = float(np.abs(res.e1 - e1_ref).max())
    # LSODA at matched accuracy: rtol = 1e-7 is the loosest setting meeting 1e-6 rad
    # (rtol = 1e-6 is *slower*: > 60 s, the step control chatters on sig(e2)^0.3)
    t = time.perf_counter()
    e1_ls, sol = scipy_run("finite", "LSODA", 1e-7, 1e-11)
    lsoda_s = time.perf_counter() - t
    return {"flexjoint_s": fj_s, "flexjoint_first_call_s": first, "flexjoint_dt_s": FINITE_DT,
            "scipy_lsoda_s": lsoda_s, "ratio_scipy_lsoda": lsoda_s / fj_s,
            "scipy_lsoda_rtol": 1e-7, "scipy_lsoda_atol": 1e-11,
            "scipy_lsoda_nfev": int(sol.nfev),
            "scipy_lsoda_max_abs_error_rad": float(np.abs(e1_ls - e1_ref).max()),
            "max_abs_error_rad": err,
            "reference": "RK4 dt=1e-5 (compiled); LSODA rtol 1e-7 agrees with it to the "
                         "scipy_lsoda_max_abs_error_rad shown",
            "scipy_lsoda_repeats": 1}


def case_batch_1000(repeats: int, n_loop: int) -> dict:
    sample = sample_parameters(1000, spread=0.2, e1_0_range=(0.0, math.radians(15.0)), rng=2024)

    th0 = REF.start - np.asarray(sample.e1_0)            # at rest with e1(0) = e1_0
    x0 = np.stack([th0, 0.0 * th0, th0, 0.0 * th0], axis=-1)
    plants = list(sample.params)
    kw = dict(dt=DT_OUT, rtol=FJ_RTOL, atol=FJ_ATOL, solver=FJ_METHOD, model=sample.nominal,
              on_failure="flag")

    def fj():
        return flexjoint.simulate(plants, FIXED_C, REF, (0.0, T_END), x0=x0,
                                  options={"n_threads": 2}, **kw)

    t = time.perf_counter()
    fj()
    first = time.perf_counter() - t
    fj_s = timeit(fj, max(1, repeats))
    res = fj()
    # identity: every run equals the same run done alone (checked on all 1000)
    worst_identity = 0.0
    for i in range(1000):
        one = flexjoint.simulate(plants[i], FIXED_C, REF, (0.0, T_END), x0=x0[i], **kw)
        worst_identity = max(worst_identity, float(np.abs(one.x - res.x[:, i]).max()))
    # loop over solve_ivp LSODA (plain-Python RHS) on the first n_loop runs, extrapolated
    worst_err = 0.0
    t = time.perf_counter()
    for i in range(n_loop):
        th0 = REF.start - sample.e1_0[i]
        e1_ls, _ = scipy_run("fixed", "LSODA", PEER_RTOL, PEER_ATOL, p=sample.params[i],
                             x0=[th0, 0.0, th0, 0.0])
    loop_s = (time.perf_counter() - t) * 1000 / n_loop
    for i in range(5, 1000, 10):
        th0 = REF.start - sample.e1_0[i]
        # accuracy of the batch vs a tight reference (same run)
        e1_ref, _ = scipy_run("fixed", "DOP853", 1e-12, 1e-14, p=sample.params[i],
                              x0=[th0, 0.0, th0, 0.0], split=True)
        worst_err = max(worst_err, float(np.abs(res.e1[:, i] - e1_ref).max()))
    return {"flexjoint_s": fj_s, "flexjoint_first_call_s": first, "n_threads": 2,
            "flexjoint_method": FJ_METHOD, "flexjoint_rtol": FJ_RTOL,
            "loop_scipy_s": loop_s, "ratio_loop_scipy": loop_s / fj_s,
            "loop_scipy_note": f"timed on {n_loop} runs, scaled to 1000",
            "max_abs_batch_minus_single_rad": worst_identity,
            "max_abs_error_rad": worst_err,
            "max_abs_error_note": "batch e1 vs solve_ivp DOP853 rtol 1e-12 (restarted at t_f)"
                                  " on every 10th run (100 runs)",
            "n_failed": int((res.status != 0).sum()), "seed": 2024}


def _sim_fitness_objective(omega: float):
    """Fitness by simulation: link response of eq. 17 to each particle's plan, per particle."""
    from scipy.integrate import solve_ivp

    def one(eps6, t_f):
        c = [0.0, 0.0, 0.0, 10 - eps6, -15 + 3 * eps6, 6 - 3 * eps6, eps6]
        w2 = omega * omega

        def rhs(t, y):
            x = t / t_f
            acc = 0.0
            for v in reversed(c):
                acc = acc * x + v
            return [y[1], w2 * (acc - y[0])]

        sol = solve_ivp(rhs, (0.0, t_f), [0.0, 0.0], method="RK45", rtol=1e-10, atol=1e-12)
        y, yd = sol.y[0, -1], sol.y[1, -1]
        return math.hypot(y - 1.0, yd / omega)

    def objective(x):
        return np.array([one(float(e), float(t)) for e, t in x])

    return objective


def case_pso_closed_form(repeats: int, with_sim: bool) -> dict:
    from flexjoint.optimize import optimize_hotp
    from flexjoint.optimize.hotp import TF_MIN_S, hotp_objective
    from flexjoint.optimize.pso import pso

    def fj():  # default backend: the compiled PSO kernel (flexjoint._compiled.closed_loop.pso_hotp)
        return optimize_hotp(P, n_particles=50, iterations=100, rng=7)

    fj_s = timeit(fj, repeats * 20, warm=3)
    best = fj()
    out = {"flexjoint_s": fj_s, "flexjoint_eps6": best.eps6, "flexjoint_tf_s": best.t_f,
           "flexjoint_residual": best.residual_normalized, "seed": 7,
           "flexjoint_api": "flexjoint.optimize.optimize_hotp (default backend 'compiled': "
                            "numba PSO kernel, closed-form eq. 45)"}

    # the numpy PSO (flexjoint.optimize.pso): the same swarm path, selectable
    def fjn():
        return optimize_hotp(P, n_particles=50, iterations=100, rng=7, backend="numpy")

    fjn_s = timeit(fjn, repeats * 10, warm=3)
    bn = fjn()
    out.update({"flexjoint_numpy_s": fjn_s, "flexjoint_numpy_tf_s": bn.t_f,
                "flexjoint_numpy_eps6": bn.eps6,
                "compiled_minus_numpy_tf_s": abs(best.t_f - bn.t_f)})
    try:
        import logging

        import pyswarms as ps

        logging.getLogger("pyswarms").setLevel(logging.ERROR)
        obj = hotp_objective(P)
        lo = np.array([0.0, TF_MIN_S])
        hi = np.array([1.0, 5.0])

        def py():
            np.random.seed(7)  # noqa: NPY002 (pyswarms draws from the global RNG)
            opt = ps.single.GlobalBestPSO(
                n_particles=50, dimensions=2, options={"c1": 2.0, "c2": 2.0, "w": 0.8},
                bounds=(lo, hi), oh_strategy={"w": "lin_variation"}, bh_strategy="nearest",
                velocity_clamp=None)
            return opt.optimize(obj, iters=100, verbose=False)

        py_s = timeit(py, repeats * 3, warm=1)
        cost, pos = py()
        out.update({"pyswarms_s": py_s, "ratio_pyswarms": py_s / fj_s,
                    "ratio_pyswarms_numpy": py_s / fjn_s,
                    "pyswarms_eps6": float(pos[0]), "pyswarms_tf_s": float(pos[1]),
                    "pyswarms_residual": float(cost),
                    "pyswarms_setup": "GlobalBestPSO, 50 particles, 100 iterations, c1=c2=2, "
                                      "w 0.8->0.4 (lin_variation), bounds clipped (nearest), "
                                      "no velocity clamp"})
    except ImportError:
        out["pyswarms_note"] = "pyswarms not installed (pip install .[bench])"
    if with_sim:
        objective = _sim_fitness_objective(P.omega)
        t = time.perf_counter()
        r = pso(objective, [(0.0, 1.0), (TF_MIN_S, 5.0)], n_particles=50, iterations=100,
                rng=7)
        sim_s = time.perf_counter() - t
        out.update({"simulated_fitness_s": sim_s, "ratio_simulated_fitness": sim_s / fj_s,
                    "ratio_simulated_fitness_numpy": sim_s / fjn_s,
                    "simulated_fitness_eps6": float(r.best_position[0]),
                    "simulated_fitness_tf_s": float(r.best_position[1]),
                    "tf_difference_s": abs(float(r.best_position[1]) - best.t_f),
                    "simulated_fitness_setup": "same PSO (flexjoint.optimize.pso, seed 7); "
                    "fitness = solve_ivp RK45 (rtol 1e-10) of eq. 17 per particle"})
    out["max_abs_error_rad"] = None
    return out


def case_reproduce() -> dict:
    with tempfile.TemporaryDirectory() as d:
        cmd = [sys.executable, "-m", "flexjoint", "reproduce", "--out", d, "--quiet"]
        t = time.perf_counter()
        p = subprocess.run(cmd, capture_output=True, text=True)
        el = time.perf_counter() - t
    out = {"flexjoint_s": el, "command": " ".join(cmd[1:]), "exit_code": p.returncode,
           "max_abs_error_rad": None}
    if p.returncode != 0:
        out["stderr_tail"] = p.stderr[-500:]
    return out


def jit_compile_time() -> dict:
    """Cold numba compile time (fresh cache directory, separate process) [s]."""
    code = ("import time,warnings;warnings.simplefilter('ignore');t=time.perf_counter();"
            "import sys;sys.argv=['x'];import runpy;"
            "from flexjoint import simulate;"
            "from flexjoint.studies.sampling import sample_parameters;"
            "from flexjoint import FixedTimeNTSMC, FiniteTimeNTSMC, JointParams, HOTP;"
            "import math;P=JointParams.paper();R=HOTP(4.2146e-3,2.928,math.radians(15),"
            "math.radians(45));F=FixedTimeNTSMC(sample_time=0.0);t0=time.perf_counter();"
            "simulate(P,F,R,dt=0.1,solver='dop853-compiled');"
            "t1=time.perf_counter();"
            "simulate(P,F,R,dt=0.1,solver='dopri-compiled');"
            "t1b=time.perf_counter();"
            "simulate(P,FiniteTimeNTSMC(sample_time=0.0),R,solver='rk4-compiled',dt=0.1);"
            "t2=time.perf_counter();s=sample_parameters(4,rng=1);"
            "simulate(list(s.params),F,R,model=P,dt=0.1,solver='dopri-compiled');"
            "t3=time.perf_counter();"
            "print(t1-t0,t1b-t1,t2-t1b,t3-t2)")
    with tempfile.TemporaryDirectory() as d:
        env = dict(os.environ, NUMBA_CACHE_DIR=d)
        p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           env=env)
    try:
        a, b, c, e = (float(v) for v in p.stdout.split())
    except ValueError:
        return {"error": p.stderr[-300:]}
    return {"dop853_single_s": a, "dopri_single_s": b, "rk4_single_s": c,
            "dopri_batch_parallel_s": e}


def machine_info() -> dict:
    cpu = "unknown"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    import numba
    import scipy

    info = {"cpu": cpu, "nproc": os.cpu_count(), "python": platform.python_version(),
            "numpy": np.__version__, "scipy": scipy.__version__, "numba": numba.__version__,
            "flexjoint": flexjoint.__version__, "platform": platform.platform()}
    for mod in ("control", "pyswarms"):
        try:
            info[mod] = __import__(mod).__version__
        except ImportError:
            info[mod] = None
    try:
        info["loadavg"] = os.getloadavg()
    except OSError:
        pass
    return info


#: variants reported next to the main flexjoint number: (key suffix, label)
_VARIANTS = (("_tuned", "tuned call"), ("_with_u_e1_read", "default, u and e1 read"),
             ("_dopri", "dopri-compiled"), ("_numpy", "numpy PSO, backend='numpy'"),
             ("_compiled", "compiled PSO kernel"))

TARGETS = {
    # the default call is the sampled loop (against scipy integrating the same sampled loop);
    # the continuous peers' targets apply to the continuous (sample_time=0) tuned call
    "default_fixed_time": [("ratio_scipy_lsoda_min_tuned", ">=", 10),
                           ("ratio_python_control_min_tuned", ">=", 30),
                           ("flexjoint_tuned_max_abs_error_rad", "<=", 1e-8),
                           ("max_abs_error_rad", "<=", 1e-8)],
    "track_cli": [],
    "single_fixed_time": [("ratio_scipy_lsoda", ">=", 8), ("ratio_python_control", ">=", 25),
                          ("max_abs_error_rad", "<=", 1e-8)],
    "single_finite_time": [("ratio_scipy_lsoda", ">=", 50), ("max_abs_error_rad", "<=", 1e-6)],
    "batch_1000": [("flexjoint_s", "<=", 2.0), ("ratio_loop_scipy", ">=", 4),
                   ("max_abs_batch_minus_single_rad", "<=", 1e-10)],
    "pso_closed_form": [("flexjoint_s", "<=", 0.010), ("ratio_pyswarms", ">=", 1.5),
                        ("ratio_simulated_fitness", ">=", 1000), ("tf_difference_s", "<=", 1e-4)],
    "reproduce": [("flexjoint_s", "<=", 60.0)],
    # studies (issue 13): measured by benchmarks/studies.py, fresh processes
    "montecarlo_1000": [("flexjoint_s", "<=", 2.0)],
    "montecarlo_100000": [("flexjoint_s", "<=", 120.0), ("peak_memory_mb", "<=", 1024.0)],
    "per_run_us": [],
    "dask_100000": [("ratio_local", "<=", 1.15)],
    "study_diy_10000": [("ratio_diy", ">=", 50.0)],
    # arms (issue 25): measured by benchmarks/arm.py (the compares: the CLI in a fresh process)
    "arm_planar2": [("ratio_mujoco", ">=", 20.0), ("ratio_diy", ">=", 50.0)],
    "arm_ur5": [("ratio_diy", ">=", 5.0)],
    "arm_compare_planar2": [("flexjoint_s", "<=", 60.0)],
    "arm_compare_ur5": [("flexjoint_s", "<=", 300.0)],
}


def verdicts(name: str, r: dict) -> list[str]:
    out = []
    for key, op, lim in TARGETS.get(name, []):
        v = r.get(key)
        if v is None:
            out.append(f"{key}: n/a")
            continue
        ok = v >= lim if op == ">=" else v <= lim
        out.append(f"{key} {v:.3g} {op} {lim:g}: {'met' if ok else 'MISSED'}")
    return out


def _study_runners() -> dict:
    """The issue-13 study cases, run by ``benchmarks/studies.py`` (fresh processes)."""

    def studies():
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        import studies as st

        return st

    def dask_100000():
        st = studies()
        return st.case_dask(100_000, None)

    return {
        "montecarlo_1000": lambda: studies().case_montecarlo_1000(),
        "montecarlo_100000": lambda: studies().case_montecarlo_large(100_000),
        "per_run_us": lambda: studies().case_per_run(),
        "dask_100000": dask_100000,
        "study_diy_10000": lambda: studies().case_diy(20, 10_000),
    }


def _arm_runners(repeats: int) -> dict:
    """The issue-25 arm cases, run by ``benchmarks/arm.py`` (``arm_compare_*``: ``flexjoint
    arm compare`` timed in a fresh process, ``flexjoint_s`` its wall time)."""

    def arm():
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        import arm as bench_arm

        return bench_arm

    return {
        "arm_planar2": lambda: arm().bench_loop("planar2", [0.0, 0.0], [60.0, -30.0], dt=1e-3,
                                                repeats=repeats, mujoco=True),
        "arm_ur5": lambda: arm().bench_loop("ur5", [0, -90, 90, -90, -90, 0],
                                            [30, -60, 60, -90, -90, 0], dt=1e-3,
                                            repeats=repeats, mujoco=False),
        "arm_compare_planar2": lambda: arm().bench_compare("arm_compare_planar2"),
        "arm_compare_ur5": lambda: arm().bench_compare("arm_compare_ur5"),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", metavar="FILE", help="write the results as JSON")
    ap.add_argument("--markdown", metavar="FILE", help="write the table as Markdown")
    ap.add_argument("--from-json", metavar="FILE",
                    help="do not run: print the table of a previous --json output")
    ap.add_argument("--cases", default="default_fixed_time,track_cli,single_fixed_time,"
                    "single_finite_time,batch_1000,pso_closed_form,reproduce")
    ap.add_argument("--repeats", type=int, default=5, help="timed repeats of slow peers")
    ap.add_argument("--quick", action="store_true",
                    help="fewer repeats, loop_scipy on 20 runs, no simulated-fitness PSO")
    args = ap.parse_args(argv)
    cases = [c.strip() for c in args.cases.split(",") if c.strip()]
    unknown = set(cases) - set(TARGETS)
    if unknown:
        ap.error(f"unknown case(s) {sorted(unknown)}; choose from {sorted(TARGETS)}")
    if args.from_json:
        with open(args.from_json) as f:
            results = json.load(f)
        text = markdown_table(results, [c for c in cases if c in results])
        if args.markdown:
            with open(args.markdown, "w") as f:
                f.write(text)
        else:
            print(text, end="")
        return 0
    rep = 1 if args.quick else max(1, args.repeats)
    results: dict = {}
    runners = {
        "default_fixed_time": lambda: case_default_fixed_time(rep),
        "track_cli": case_track_cli,
        "single_fixed_time": lambda: case_single_fixed_time(rep),
        "single_finite_time": lambda: case_single_finite_time(rep),
        "batch_1000": lambda: case_batch_1000(rep, 20 if args.quick else 100),
        "pso_closed_form": lambda: case_pso_closed_form(rep, not args.quick),
        "reproduce": case_reproduce,
        **_study_runners(),
        **_arm_runners(rep),
    }
    for c in cases:
        print(f"running {c} ...", file=sys.stderr, flush=True)
        results[c] = runners[c]()
    results["_jit_compile_s"] = jit_compile_time()
    results["_machine"] = machine_info()
    # table
    print(f"{'case':<20} {'flexjoint [s]':>14} {'peer':<18} {'peer [s]':>10} {'ratio':>9} "
          f"{'max|err| [rad]':>15}")
    for c in cases:
        r = results[c]
        peers = [k[:-2] for k in r if k.endswith("_s") and k != "flexjoint_s"
                 and f"ratio_{k[:-2]}" in r]
        err = r.get("max_abs_error_rad")
        err_s = f"{err:.2e}" if isinstance(err, float) else "-"
        first = True
        for pname in peers or [None]:
            left = (f"{c:<20} {r.get('flexjoint_s', math.nan):>14.4g}" if first
                    else f"{'':<20} {'':>14}")
            if pname:
                mid = f"{pname:<18} {r[pname + '_s']:>10.4g} {r['ratio_' + pname]:>8.1f}x"
            else:
                mid = f"{'-':<18} {'-':>10} {'-':>9}"
            print(left, mid, f"{err_s if first else '':>15}")
            first = False
        for suffix, label in _VARIANTS:
            if f"flexjoint{suffix}_s" in r:
                extra = ", ".join(f"{k[6:-len(suffix)]} {r[k]:.1f}x" for k in r
                                  if k.startswith("ratio_") and k.endswith(suffix))
                print(f"{'  (' + label + ')':<20} {r[f'flexjoint{suffix}_s']:>14.4g} {extra}")
        for v in verdicts(c, r):
            print(f"{'':<22}{v}")
    jc = results["_jit_compile_s"]
    print("JIT compile (cold cache, separate process) [s]: "
          + ", ".join(f"{k}={v:.2f}" for k, v in jc.items() if isinstance(v, float)))
    m = results["_machine"]
    print(f"machine: {m['cpu']}, {m['nproc']} cores, load {m.get('loadavg')}; "
          f"python {m['python']}, numpy {m['numpy']}, scipy {m['scipy']}, numba {m['numba']}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=2, sort_keys=True)
    if args.markdown:
        with open(args.markdown, "w") as f:
            f.write(markdown_table(results, cases))
    return 0


def markdown_table(results: dict, cases: list[str]) -> str:
    """The results as a Markdown table (for README / docs/performance.md)."""
    lines = ["| case | flexjoint [s] | peer | peer [s] | speed-up | max abs e1 error [rad] |",
             "|---|---|---|---|---|---|"]
    for c in cases:
        r = results[c]
        peers = [k[:-2] for k in r if k.endswith("_s") and k != "flexjoint_s"
                 and f"ratio_{k[:-2]}" in r]
        err = r.get("max_abs_error_rad")
        err_s = f"{err:.1e}" if isinstance(err, float) else "–"
        for j, pn in enumerate(peers or [None]):
            head = f"| {c} | {r.get('flexjoint_s', math.nan):.4g} |" if j == 0 else "| | |"
            mid = (f" {pn} | {r[pn + '_s']:.4g} | {r['ratio_' + pn]:.1f}× |" if pn
                   else " – | – | – |")
            lines.append(f"{head}{mid} {err_s if j == 0 else ''} |")
        for suffix, label in _VARIANTS:
            if f"flexjoint{suffix}_s" in r:
                extra = ", ".join(f"{r[k]:.1f}× vs {k[6:-len(suffix)]}" for k in r
                                  if k.startswith("ratio_") and k.endswith(suffix))
                e = r.get(f"flexjoint{suffix}_max_abs_error_rad")
                e_s = f"{e:.1e}" if isinstance(e, float) else ""
                lines.append(f"| {c} ({label}) | {r[f'flexjoint{suffix}_s']:.4g} | "
                             f"| | {extra} | {e_s} |")
    m = results.get("_machine", {})
    jc = results.get("_jit_compile_s", {})
    lines.append("")
    lines.append("Targets of issue 5:")
    lines.append("")
    for c in cases:
        lines.append(f"- `{c}`: " + "; ".join(verdicts(c, results[c])))
    load = m.get("loadavg")
    load = ", ".join(f"{v:.2f}" for v in load) if load else "n/a"
    lines.append("")
    lines.append(f"Machine: {m.get('cpu')}, {m.get('nproc')} cores (load average "
                 f"{load}), Python {m.get('python')}, numpy {m.get('numpy')}, "
                 f"scipy {m.get('scipy')}, numba {m.get('numba')}, python-control "
                 f"{m.get('control')}, pyswarms {m.get('pyswarms')}. Medians of warm repeats; "
                 "cold JIT compile (fresh cache, once per machine): "
                 + ", ".join(f"{k} {v:.1f} s" for k, v in jc.items() if isinstance(v, float))
                 + ".")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    raise SystemExit(main())
