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

from flexjoint._compiled import closed_loop as K  # noqa: E402
from flexjoint._compiled import lanes as L  # noqa: E402

TS = 5e-4              # 2 kHz sampling
T_END = 4.0            # past t_f = 2.928 s: residual and chattering have samples
BOUND = 1e6


def _problem(B, law, seed):
    """``B`` Monte Carlo samples of the default study (paper plant ±20 %, its disturbances)."""
    from flexjoint._compiled.study_kernels import pack_comb  # noqa: F401 (rows' format)
    from flexjoint.models.params import JointParams
    from flexjoint.simulation.backends.compiled import pack_controller, pack_reference
    from flexjoint.studies import montecarlo as mc

    cfg = mc.MonteCarloConfig(t_end=T_END)
    nominal = JointParams.paper()
    ref = mc.default_reference()
    inputs = mc.sample_inputs(cfg, nominal, np.random.default_rng(seed), B)
    plants, dists, step_times, y0 = mc._study_pack(nominal, ref, cfg, inputs)
    refc, refs = pack_reference(ref)
    gains = pack_controller(mc.default_controllers()[law])
    return dict(plants=plants, refc=refc, refs=refs, gains=gains, dists=dists,
                step_times=step_times, y0=y0, t_f=float(ref.t_f), tol=cfg.tol)


def _direct_rows(dists):
    """The comb rows as the direct-sine rows of ``closed_loop.disturbance_eval`` (the same
    frequencies ``ω_0 + k Δω`` and phases ``atan2(sin φ_k, cos φ_k)`` as the comb's)."""
    B = dists.shape[0]
    m = int(dists[0, 8])
    D = np.zeros((B, 2 + 3 * (1 + m)))
    D[:, :5] = dists[:, :5]
    for k in range(m):
        D[:, 5 + 3 * k] = dists[:, 5]
        D[:, 6 + 3 * k] = dists[:, 6] + k * dists[:, 7]
        D[:, 7 + 3 * k] = np.arctan2(dists[:, 9 + m + k], dists[:, 9 + k])
    return D


def _reference(p, substeps, n_samples, chunk=64):
    """Histories of ``rk4_zoh_batch`` at the sample instants: ``(t, y, aux, status, t_fail,
    n_rhs)``."""
    B = p["plants"].shape[0]
    dt = TS / substeps
    n_steps = n_samples * substeps
    keep = np.arange(0, n_steps + 1, substeps, dtype=np.int64)
    D = _direct_rows(p["dists"])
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

#: bounds the lanes kernel meets against the reference on the 256 samples (relative):
#: fixed-time every metric; finite-time the sign-like terms (sig(e)^α near 0, the
#: chattering of the sampled law) move by ~1e-9..1e-6 on a 1-ulp change of the law
FIXED_REL = 1e-12


@pytest.mark.parametrize("substeps", [1, 3])
def test_fixed_time_equals_reference(substeps):
    p = _problem(256, "fixed-time", seed=11)
    t, y, aux, st_ref, tf_ref, nr_ref = _reference(p, substeps, N_SAMPLES)
    assert (st_ref == 0).all()
    ref = _reduce_reference(t, y, aux, p["t_f"], p["tol"], TS)
    m, st, tf, nr = _lanes(p, substeps, N_SAMPLES)
    assert (st == 0).all()
    np.testing.assert_array_equal(nr, nr_ref)
    np.testing.assert_array_equal(tf, tf_ref)
    assert np.isfinite(ref).all() or np.array_equal(np.isnan(ref), np.isnan(m))
    rel = _rel(m, ref)
    assert rel.max(axis=0).max() <= FIXED_REL, rel.max(axis=0)


#: finite-time law: measured maxima over the 256 samples (relative), with margin
FINITE_REL = {0: 1e-6, 1: 0.0, 2: 1e-9, 3: 1e-9, 4: 1e-9, 5: 1e-4}


@pytest.mark.parametrize("substeps", [1, 3])
def test_finite_time_close_to_reference(substeps):
    p = _problem(256, "finite-time", seed=12)
    t, y, aux, st_ref, tf_ref, nr_ref = _reference(p, substeps, N_SAMPLES)
    ref = _reduce_reference(t, y, aux, p["t_f"], p["tol"], TS)
    m, st, tf, nr = _lanes(p, substeps, N_SAMPLES)
    np.testing.assert_array_equal(st, st_ref)
    rel = _rel(m, ref)
    worst = rel.max(axis=0)
    for i, bound in FINITE_REL.items():
        assert worst[i] <= bound, (i, worst)
