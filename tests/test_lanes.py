"""The lockstep-lanes reduce kernel (flexjoint._compiled.lanes) against an independent reference.

Reference: the per-run sampled integrator ``closed_loop.rk4_zoh_batch`` (scalar code, libm,
direct sines) with full histories at the sample instants, reduced to the METRICS of
``simulate(..., reduce=...)`` with numpy from their definitions (``_reduce_reference``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("numba")

from _helpers import direct_rows, study_problem  # noqa: E402
from flexjoint._compiled import closed_loop as K  # noqa: E402
from flexjoint._compiled import lanes as L  # noqa: E402

TS = 5e-4              # 2 kHz sampling
T_END = 4.0            # past t_f = 2.928 s: residual and chattering have samples
BOUND = 1e6


def _problem(B, law, seed):
    """``B`` Monte Carlo samples of the default study (paper plant ±20 %, its disturbances)."""
    return study_problem(B, law, seed, T_END)


def _reference(p, substeps, n_samples, chunk=64):
    """Histories of ``rk4_zoh_batch`` at the sample instants: ``(t, y, aux, status, t_fail,
    n_rhs)``."""
    B = p["plants"].shape[0]
    dt = TS / substeps
    n_steps = n_samples * substeps
    keep = np.arange(0, n_steps + 1, substeps, dtype=np.int64)
    D = direct_rows(p["dists"])
    ys, auxs, sts, tfs, nrs = [], [], [], [], []
    for a in range(0, B, chunk):
        b = min(B, a + chunk)
        n = b - a
        out_y = np.full((n, keep.size, 5), np.nan)
        out_aux = np.full((n, keep.size, 4), np.nan)
        st = np.zeros(n, np.int64)
        tf = np.zeros(n)
        nr = np.zeros(n, np.int64)
        K.rk4_zoh_batch(p["plants"][a:b],
                        np.ascontiguousarray(np.broadcast_to(p["refc"], (n, *p["refc"].shape))),
                        np.ascontiguousarray(np.broadcast_to(p["refs"], (n, 5))),
                        np.ascontiguousarray(np.broadcast_to(p["gains"], (n, 9))),
                        D[a:b], p["step_times"][a:b], p["y0"][a:b], 0.0, dt, n_steps, keep,
                        BOUND, out_y, out_aux, st, tf, np.zeros(n, np.int64), nr, substeps)
        ys.append(out_y)
        auxs.append(out_aux)
        sts.append(st)
        tfs.append(tf)
        nrs.append(nr)
    t = 0.0 + dt * keep
    return (t, np.concatenate(ys), np.concatenate(auxs), np.concatenate(sts),
            np.concatenate(tfs), np.concatenate(nrs))


def _reduce_reference(t, y, aux, t_f, tol, ts):
    """The six METRICS of every run from its history (definitions of the reduce metrics)."""
    B = y.shape[0]
    N = t.size - 1
    out = np.full((B, 6), np.nan)
    after = t >= t_f
    for r in range(B):
        E = y[r, :, 0] - y[r, :, 2]
        tau = aux[r, :, 0]
        a = np.abs(aux[r, :, 2])
        if after.any():
            out[r, 0] = (E[after].max() - E[after].min()) / 2
        above = np.flatnonzero(a >= tol)
        j = above[-1] if above.size else -1
        out[r, 1] = np.nan if j == N else t[j + 1]
        out[r, 2] = np.abs(tau).max()
        out[r, 3] = a.max()
        out[r, 4] = ts * (math.fsum(a) - (a[0] + a[-1]) / 2)
        dtau = np.diff(tau)[after[:-1]]
        out[r, 5] = math.sqrt(math.fsum(dtau * dtau) / dtau.size) if dtau.size else np.nan
    return out


def _lanes(p, substeps, n_samples, kernel=None):
    B = p["plants"].shape[0]
    out_m = np.full((B, 6), -1.0)
    st = np.full(B, -1, np.int64)
    tf = np.full(B, -1.0)
    nr = np.full(B, -1, np.int64)
    (kernel or L.study_zoh_batch_lanes)(
        p["plants"], p["refc"], p["refs"], p["gains"], p["dists"], p["step_times"], p["y0"],
        0.0, TS, substeps, n_samples, p["t_f"], p["tol"], BOUND, out_m, st, tf, nr)
    return out_m, st, tf, nr


def _rel(a, b):
    """Relative difference, 0 where both are equal (nan == nan included)."""
    same = (a == b) | (np.isnan(a) & np.isnan(b))
    with np.errstate(invalid="ignore", divide="ignore"):
        d = np.abs(a - b) / np.maximum(np.abs(a), np.abs(b))
    return np.where(same, 0.0, d)


N_SAMPLES = int(round(T_END / TS))
#: convergence tolerance per law [rad], below the runs' max |e1| (~4e-4 fixed-time, ~1.3e-6
#: finite-time) so that the convergence time is a real crossing, not t0
TOL = {"fixed-time": 1e-4, "finite-time": 5e-7}


def _compare(law, B, substeps, seed):
    p = _problem(B, law, seed=seed)
    p["tol"] = TOL[law]
    t, y, aux, st_ref, tf_ref, nr_ref = _reference(p, substeps, N_SAMPLES)
    ref = _reduce_reference(t, y, aux, p["t_f"], p["tol"], TS)
    m, st, tf, nr = _lanes(p, substeps, N_SAMPLES)
    return p, ref, m, (st, tf, nr), (st_ref, tf_ref, nr_ref)


#: the fixed-time law: every metric (brief: 1e-12 relative; measured max 5.9e-13, on
#: max |e1| with 3 substeps: what is left is the disturbance's rounding, comb against direct
#: sines, ~1e-13 N·m, and 1-ulp differences of exp/log/sin)
FIXED_REL = 1e-12
#: the finite-time law: sig(e)^α near e = 0 and tanh(ω s/2) turn a 1-ulp change of the law
#: into more; measured max 1e-12 over the 256 samples (peak torque, 3 substeps); bound 1e-10,
#: and the convergence time within one sample period (a crossing of tol may move by a sample)
FINITE_REL = 1e-10


def _check(law, B, substeps, seed):
    p, ref, m, (st, tf, nr), (st_ref, tf_ref, nr_ref) = _compare(law, B, substeps, seed)
    assert (st_ref == 0).all() and (st == 0).all()
    np.testing.assert_array_equal(nr, nr_ref)
    np.testing.assert_array_equal(tf, tf_ref)
    np.testing.assert_array_equal(np.isnan(m), np.isnan(ref))
    assert np.isfinite(np.delete(ref, 1, axis=1)).all()
    conv = ref[:, 1]
    # the convergence time is a real crossing for a fair share of the runs (nan: |e1| is
    # still >= tol at the end, the disturbances keep it there)
    assert (np.isfinite(conv) & (conv > 0.0)).mean() > 0.2
    rel = _rel(m, ref)
    if law == "fixed-time":
        assert rel.max() <= FIXED_REL, rel.max(axis=0)
    else:
        others = np.delete(rel, 1, axis=1)
        assert others.max() <= FINITE_REL, rel.max(axis=0)
        ok = np.isfinite(ref[:, 1])
        assert np.abs(m[ok, 1] - ref[ok, 1]).max() <= TS * (1 + 1e-9)
    return rel


@pytest.mark.parametrize("law", ["fixed-time", "finite-time"])
def test_equals_reference_quick(law):
    _check(law, 40, 1, seed=5)                 # 40: a ragged last block


@pytest.mark.slow
@pytest.mark.parametrize("substeps", [1, 3])
@pytest.mark.parametrize("law", ["fixed-time", "finite-time"])
def test_equals_reference_256(law, substeps):
    _check(law, 256, substeps, seed=11 if law == "fixed-time" else 12)


# ---------------------------------------------------------------------------------------
# failed lanes, ragged blocks, threads
# ---------------------------------------------------------------------------------------
def test_diverging_lanes_flagged_neighbours_untouched():
    """37 runs (a ragged block): three fail -- negative stiffness (the link leaves the
    envelope), a 1e12 N·m step (past the bound), a NaN initial state -- each with the code
    and time the reference gives it; the other 34 are bit for bit those of a batch without
    the failing runs, and equal to the reference."""
    p = _problem(37, "fixed-time", seed=3)
    bad_env, bad_bound, bad_nan = 4, 20, 36
    q = {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in p.items()}
    q["plants"][bad_env, 0] = -q["plants"][bad_env, 0]
    q["dists"][bad_bound, 0] = 1e12
    q["step_times"][bad_bound] = 0.5
    q["y0"][bad_nan, 1] = np.nan
    n_samples = 4000                           # 2 s
    m, st, tf, nr = _lanes(q, 1, n_samples)
    t, y, aux, st_ref, tf_ref, nr_ref = _reference(q, 1, n_samples)
    # the reference has no envelope: find its first sample outside it from the history
    from flexjoint.studies import montecarlo as mc

    qd = mc.default_reference().evaluate(t, order=0)[0]
    y0 = q["y0"][bad_env]
    lim1 = math.pi + abs(y0[0] - qd[0])
    lim2 = math.pi + abs(y0[0] - y0[2])
    E = y[bad_env, :, 0] - y[bad_env, :, 2]
    out = (np.abs(y[bad_env, :, 0] - qd) > lim1) | (np.abs(E) > lim2)
    assert out.any()
    j = int(np.argmax(out))
    assert st[bad_env] == L.STATUS_DIVERGED and tf[bad_env] == t[j]
    assert st[bad_bound] == st_ref[bad_bound] == K.STATUS_OUT_OF_BOUND
    assert tf[bad_bound] == tf_ref[bad_bound]
    assert st[bad_nan] == st_ref[bad_nan] == K.STATUS_NONFINITE and tf[bad_nan] == 0.0
    for b in (bad_env, bad_bound, bad_nan):
        assert np.isnan(m[b]).all()
    good = np.setdiff1d(np.arange(37), [bad_env, bad_bound, bad_nan])
    assert (st[good] == 0).all()
    sub = {k: (v[good] if isinstance(v, np.ndarray) and v.ndim >= 1 and v.shape[0] == 37
               else v) for k, v in q.items()}
    m2, st2, tf2, nr2 = _lanes(sub, 1, n_samples)
    np.testing.assert_array_equal(m2, m[good])
    np.testing.assert_array_equal(nr2, nr[good])
    ref = _reduce_reference(t, y[good], aux[good], p["t_f"], p["tol"], TS)
    assert _rel(m[good], ref).max() <= FIXED_REL


@pytest.mark.slow
def test_threads_and_widths_agree():
    """1 and 2 threads, and another lane width, give the very same numbers (the lanes are
    independent: a run's arithmetic does not depend on its neighbours or its block)."""
    import numba

    p = _problem(23, "finite-time", seed=8)
    old = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        a = _lanes(p, 2, 600)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        b = _lanes(p, 2, 600)
    finally:
        numba.set_num_threads(old)
    other = L.make_study_zoh_batch_lanes(8)[0]
    c = _lanes(p, 2, 600, kernel=other)
    for x, y, z in zip(a, b, c, strict=True):
        np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(x, z)


# ---------------------------------------------------------------------------------------
# the polynomial elementary functions against libm
# ---------------------------------------------------------------------------------------
def _ulp_error(fn_poly, fn_libm, x):
    from numba import njit

    @njit
    def ev(x, out):
        for i in range(x.size):
            out[i] = fn_poly(x[i])

    @njit
    def rf(x, out):
        for i in range(x.size):
            out[i] = fn_libm(x[i])

    a = np.empty_like(x)
    b = np.empty_like(x)
    ev(x, a)
    rf(x, b)
    return np.max(np.abs(a - b) / np.spacing(np.abs(b)))


def _sin_v(x):
    return L.sincos_v(x)[0]


def _cos_v(x):
    return L.sincos_v(x)[1]


try:
    from numba import njit as _njit

    _sin_v = _njit(_sin_v)
    _cos_v = _njit(_cos_v)
except ImportError:  # pragma: no cover - numba is a core dependency
    pass


_RNG = np.random.default_rng(2026)
_N = 10**6


@pytest.mark.parametrize("name, poly, libm, x, max_ulp", [
    # exp: the law's arguments α ln|e1|, α_s ln|s|, |e1| ln ξ (and the full range)
    ("exp", L.exp_v, math.exp, _RNG.uniform(-745.0, 709.0, _N), 1.0),
    ("exp law", L.exp_v, math.exp, _RNG.uniform(-50.0, 15.0, _N), 1.0),
    # log: |e1|, |s| from subnormal to large
    ("log", L.log_v, math.log, 10.0 ** _RNG.uniform(-310.0, 8.0, _N), 1.0),
    ("log near 1", L.log_v, math.log, _RNG.uniform(0.5, 2.0, _N), 1.0),
    # sin/cos: the plant's η and the disturbance phases (|ω t + φ| <= ~800 rad)
    ("sin", _sin_v, math.sin, _RNG.uniform(-1000.0, 1000.0, _N), 1.0),
    ("cos", _cos_v, math.cos, _RNG.uniform(-1000.0, 1000.0, _N), 1.0),
    # tanh(ω s/2) of the finite-time law and its expm1
    ("tanh", L.tanh_v, math.tanh, _RNG.uniform(-25.0, 25.0, _N), 4.0),
    ("tanh small", L.tanh_v, math.tanh, 10.0 ** _RNG.uniform(-12.0, 0.0, _N), 4.0),
    ("expm1", L.expm1_v, math.expm1, _RNG.uniform(0.0, 40.0, _N), 2.0),
])
def test_polynomials_within_ulps_of_libm(name, poly, libm, x, max_ulp):
    assert _ulp_error(poly, libm, x) <= max_ulp


def test_special_values():
    from numba import njit

    @njit
    def f(x):
        return L.exp_v(x), L.log_v(x)

    assert f(-1e4)[0] == 0.0 and f(1e4)[0] == math.inf and f(-800.0)[0] == 0.0
    assert f(-745.0)[0] == math.exp(-745.0)        # the smallest subnormal
    assert math.isnan(f(math.nan)[0]) and math.isnan(f(math.nan)[1])
    assert f(math.inf)[1] == math.inf
    assert f(5e-324)[1] == math.log(5e-324)
    assert f(0.0)[0] == 1.0 and f(1.0)[1] == 0.0


# ---------------------------------------------------------------------------------------
# the scalar kernel of the same signature (study_kernels.study_zoh_batch)
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("law", ["fixed-time", "finite-time"])
def test_same_as_scalar_study_zoh_batch(law):
    """Same metrics (to the scalar kernel's plain sums and libm: 1e-12 relative), status,
    failure time and law evaluations as the scalar reduce kernel, failures included."""
    from flexjoint._compiled import study_kernels as sk

    p = _problem(40, law, seed=21)
    p["tol"] = TOL[law]
    p["plants"][7, 0] = -p["plants"][7, 0]       # leaves the envelope
    p["dists"][30, 0] = 1e12                      # past the bound
    p["step_times"][30] = 0.25
    outs = []
    for kernel in (L.study_zoh_batch_lanes, sk.study_zoh_batch):
        outs.append(_lanes(p, 2, 3000, kernel=kernel))
    (m, st, tf, nr), (m2, st2, tf2, nr2) = outs
    np.testing.assert_array_equal(st, st2)
    np.testing.assert_array_equal(tf, tf2)
    np.testing.assert_array_equal(nr, nr2)
    assert st[7] == L.STATUS_DIVERGED and st[30] == K.STATUS_OUT_OF_BOUND
    assert _rel(m, m2).max() <= (FIXED_REL if law == "fixed-time" else FINITE_REL)
