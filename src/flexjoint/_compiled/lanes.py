"""Lockstep-lanes batch kernel of the sampled single joint, metrics reduced in the kernel.

:func:`study_zoh_batch_lanes` has the signature and semantics of the scalar
``study_kernels.study_zoh_batch`` (the per-run metrics of ``simulate(..., reduce=...)`` for a
sampled controller, zero-order hold): the loop of :func:`closed_loop.rk4_zoh_integrate` (law
once per sample at ``t_k`` with the state at ``t_k``; ``τ`` and the disturbance ``d(t_k)``
held over ``substeps`` classical RK4 plant steps of ``dt = ts/substeps``; the controller state
advanced by ``dt·ż(t_k)`` per substep) with the metrics folded in at the sample instants.

How it is fast
--------------
``W`` runs (:data:`LANES`) advance together as structure-of-arrays *lanes*: every quantity of
the loop is a row of ``W`` numbers in one flat work array (row ``v`` at ``[v*W, v*W + W)``,
constant offsets, so LLVM sees that rows do not overlap), and every stage of a sample is a
loop over the lanes with no branch and no call in its body, which LLVM turns into AVX-512 /
AVX2 vector code. What would stop it:

* the law's branches (``|e1| <= ξ``, ``e1 = 0``, ``s = 0``, the signs): both sides are
  computed and selected (the same operations, in the same order, as
  :func:`closed_loop.fixed_time_law` / :func:`closed_loop.finite_time_law`);
* ``math.exp``/``math.log``/``math.sin``/``math.tanh`` (libm calls; numba 0.68 / llvmlite 0.50
  have no SVML here): inlined polynomial versions below (:func:`exp_v`, :func:`log_v`,
  :func:`sincos_v`, :func:`expm1_v`, :func:`tanh_v`) that equal libm to ~1 ulp (tested on 10⁶
  arguments over the ranges the law uses);
* a failed run: its lane is frozen (selects keep its state) with its status and time, the
  others continue; a block whose lanes have all failed stops.

The reference plan ``(ϑ̃, ϑ̃', ϑ̃'')`` and the sample time are shared by the lanes (one scalar
evaluation per sample, :func:`closed_loop.reference_eval`). The comb disturbance of a study
row is evaluated as :func:`closed_loop.comb_disturbance` does (same Horner chains, the same
fdlibm ``sincos`` polynomials; only the single sinusoid's ``math.sin`` is the polynomial one).
Blocks of ``W`` runs are spread over the threads with ``prange`` (``numba.set_num_threads``
applies); the last block may be ragged (its idle lanes repeat the block's last run and are not
written back).

Equal to the per-run path (``closed_loop.rk4_zoh_batch`` on the direct sines, metrics reduced
with numpy) within 1e-12 relative on every metric for the fixed-time law (measured max 5.9e-13
on 256 samples; what is left is the disturbance's rounding, comb against direct sines, ~1e-13
N·m, and the 1-ulp differences of the polynomials); for the finite-time law within 1e-10
(measured max 1e-12) and the convergence time within one sample period
(tests/test_lanes.py). A lane's numbers do not depend on its neighbours, its block, the lane
width or the number of threads (bit for bit).

Differences from the scalar ``study_zoh_batch`` (same semantics): the IAE's sums are
compensated (Kahan) and its ``h`` is ``ts``; the envelope's ``q_d`` is the plan ``r(t)``
itself (the scalar kernel uses the tracked reference, which differs only with the eq. 18
gravity term, ``refs[3] != 0``); the powers, ``sin`` and ``tanh`` are the polynomial ones.

The law's kind is a runtime value (``gains[0]``): one specialisation serves both laws.
"""

from __future__ import annotations

import math
import types as types_

import numpy as np
from llvmlite import ir
from numba import njit, prange
from numba.core import types
from numba.extending import intrinsic

from flexjoint._compiled.closed_loop import (
    _COMB_HEAD,
    KIND_FIXED_TIME,
    STATUS_OK,
    STATUS_OUT_OF_BOUND,
    _horner,
    reference_eval,
)

__all__ = [
    "LANES",
    "N_METRICS",
    "STATUS_DIVERGED",
    "ENVELOPE_RAD",
    "exp_v",
    "expm1_v",
    "log_v",
    "sincos_v",
    "tanh_v",
    "make_study_zoh_batch_lanes",
    "study_zoh_batch_lanes",
]

#: lanes per block of the shipped kernel: the fastest width measured (benchmarks/lanes.py,
#: one thread, 6 s runs: 239 µs/run at 32 lanes against 328 at 64 and 483 at 16, fixed-time;
#: 210/302/424 finite-time); 64 lanes' work rows (~50 KB) no longer fit the 48 KB L1
LANES = 32
#: metrics per run (``flexjoint.simulation.reduce.METRICS`` order)
N_METRICS = 6
#: status of a run that left the envelope (the bound's code, as the driver's)
STATUS_DIVERGED = STATUS_OUT_OF_BOUND
#: the driver's ENVELOPE_RAD
ENVELOPE_RAD = math.pi


#: helpers compiled as ordinary functions (``error_model="numpy"``, as the kernel's, so a
#: division stays IEEE) that LLVM inlines into the lane loops, which still vectorise: inlining
#: them in numba's IR instead (``inline="always"``) costs ~4 s more of the numba front end on
#: a cold cache, for the same machine code speed. The exp/log family and the laws stay
#: numba-inlined: called, their lane loops no longer vectorise (~1.7x slower kernel).
_LLVM_INLINED = ("sincos_v", "_plant_v", "_code", "_plan_position")


# ---------------------------------------------------------------------------------------
# bit casts (vectorisable: LLVM bitcasts)
# ---------------------------------------------------------------------------------------
@intrinsic
def _f2i(typingctx, x):
    """The IEEE bits of a float64 as an int64."""
    sig = types.int64(types.float64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return sig, codegen


@intrinsic
def _i2f(typingctx, x):
    """The float64 whose IEEE bits are the int64 ``x``."""
    sig = types.float64(types.int64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return sig, codegen


# ---------------------------------------------------------------------------------------
# polynomial elementary functions (branch-free: selects only)
# ---------------------------------------------------------------------------------------
_INV_LN2 = 1.44269504088896338700e+00
# Cody-Waite: ln 2 = _LN2_HI + _LN2_LO, _LN2_HI with 11 trailing zero bits (k·_LN2_HI exact
# for |k| < 2048), as fdlibm
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
# Taylor coefficients 1/n!, n = 2..13 (|r| <= ln2/2: truncation r^14/14! < 5e-18)
_E2 = 1.0 / 2.0
_E3 = 1.0 / 6.0
_E4 = 1.0 / 24.0
_E5 = 1.0 / 120.0
_E6 = 1.0 / 720.0
_E7 = 1.0 / 5040.0
_E8 = 1.0 / 40320.0
_E9 = 1.0 / 362880.0
_E10 = 1.0 / 3628800.0
_E11 = 1.0 / 39916800.0
_E12 = 1.0 / 479001600.0
_E13 = 1.0 / 6227020800.0


@njit(cache=True, inline="always")
def _exp_reduce(x):
    """``x = k ln2 + r``: ``(k, r, expm1(r))`` with ``|r| <= ln2/2`` (x clamped to ±1000)."""
    xc = x if x > -1000.0 else -1000.0
    xc = xc if xc < 1000.0 else 1000.0
    kf = math.floor(xc * _INV_LN2 + 0.5)
    r = (xc - kf * _LN2_HI) - kf * _LN2_LO
    q = _E2 + r * (_E3 + r * (_E4 + r * (_E5 + r * (_E6 + r * (_E7 + r * (
        _E8 + r * (_E9 + r * (_E10 + r * (_E11 + r * (_E12 + r * _E13))))))))))
    p = r + (r * r) * q
    return np.int64(kf), p


@njit(cache=True, inline="always")
def exp_v(x):
    """``e^x`` (Cody-Waite reduction, Taylor polynomial of degree 13; within 1 ulp of libm,
    gradual underflow to 0 and overflow to inf by two exact scalings; NaN stays NaN)."""
    k, p = _exp_reduce(x)
    y = 1.0 + p
    k1 = k >> 1
    k2 = k - k1
    y = (y * _i2f((k1 + 1023) << 52)) * _i2f((k2 + 1023) << 52)
    return x if x != x else y


@njit(cache=True, inline="always")
def expm1_v(x):
    """``e^x − 1`` for ``0 <= x <= 700`` (``2^k·expm1(r) + (2^k − 1)``, one rounding)."""
    k, p = _exp_reduce(x)
    s = _i2f((k + 1023) << 52)
    return s * p + (s - 1.0)


@njit(cache=True, inline="always")
def tanh_v(x):
    """``tanh x`` as ``expm1(2|x|)/(expm1(2|x|) + 2)`` with the sign of ``x`` (~2 ulp)."""
    ax = abs(x)
    y = 2.0 * ax
    y = y if y < 40.0 else 40.0          # tanh(20) rounds to 1
    em = expm1_v(y)
    th = em / (em + 2.0)
    th = th if x >= 0.0 else -th
    return x if x != x else th


# fdlibm e_log.c: log(1+f) = f - hfsq + s(hfsq + R), s = f/(2+f), R the atanh series of s
_LG1 = 6.666666666666735130e-01
_LG2 = 3.999999999940941908e-01
_LG3 = 2.857142874366239149e-01
_LG4 = 2.222219843214978396e-01
_LG5 = 1.818357216161805012e-01
_LG6 = 1.531383769920937332e-01
_LG7 = 1.479819860511658591e-01
_TWO54 = 1.80143985094819840000e+16
_MIN_NORMAL = 2.2250738585072014e-308


@njit(cache=True, inline="always")
def log_v(x):
    """``ln x`` for ``x > 0`` (fdlibm's reduction to ``[√2/2, √2)`` and atanh series; within
    1 ulp of libm, subnormals included; ``inf`` and NaN returned as given)."""
    sub = x < _MIN_NORMAL
    xs = x * _TWO54 if sub else x
    hx = _f2i(xs)
    k = (hx >> 52) - 1023
    k = k - 54 if sub else k
    hm = hx & 0x000FFFFFFFFFFFFF
    i = (hm + 0x95F6400000000) & 0x10000000000000
    xm = _i2f(hm | (i ^ 0x3FF0000000000000))     # x·2^-k or x·2^-(k+1), in [√2/2, √2)
    k = k + (i >> 52)
    f = xm - 1.0
    s = f / (2.0 + f)
    z = s * s
    w = z * z
    t1 = w * (_LG2 + w * (_LG4 + w * _LG6))
    t2 = z * (_LG1 + w * (_LG3 + w * (_LG5 + w * _LG7)))
    R = t2 + t1
    hfsq = 0.5 * f * f
    dk = float(k)
    y = dk * _LN2_HI - ((hfsq - (s * (hfsq + R) + dk * _LN2_LO)) - f)
    special = (x != x) | (x == math.inf)
    return x if special else y


# fdlibm k_sin.c / k_cos.c after a two-part reduction by π/2 (closed_loop.sincos, branch-free)
_INV_PIO2 = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e+00
_PIO2_1T = 6.07710050650619224932e-11
_S1, _S2, _S3, _S4, _S5, _S6 = (
    -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04,
    2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10)
_C1, _C2, _C3, _C4, _C5, _C6 = (
    4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05,
    -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11)


@njit(cache=True, error_model="numpy")   # inlined by LLVM: _LLVM_INLINED
def sincos_v(x):
    """``(sin x, cos x)`` for ``|x| < 1e6`` rad: the operations of
    :func:`closed_loop.sincos` (bit for bit its values) with the quadrant selected, not
    branched on."""
    n = math.floor(x * _INV_PIO2 + 0.5)
    y = (x - n * _PIO2_1) - n * _PIO2_1T
    z = y * y
    r = _S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))
    sn = y + (z * y) * (_S1 + z * r)
    hz = 0.5 * z
    w = 1.0 - hz
    cs = w + (((1.0 - w) - hz)
              + z * (z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))))
    q = np.int64(n) & 3
    odd = (q & 1) == 1
    neg_s = q >= 2
    neg_c = (q == 1) | (q == 2)
    s_ = cs if odd else sn
    c_ = sn if odd else cs
    s_ = -s_ if neg_s else s_
    c_ = -c_ if neg_c else c_
    return s_, c_


# ---------------------------------------------------------------------------------------
# the laws, branch-free (same operations and order as closed_loop's)
# ---------------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def _fixed_time_mid(e1, e2, phi, la, alpha, xi, a, b, c, lxi):
    """The middle of :func:`closed_loop.fixed_time_law` with selects, ``la = ln|e1|`` (0 for
    ``e1 = 0``) given: ``(u + k_s·reach, s)`` (the same operations in the same order; the
    caller ends with ``|s|^{α_s}``)."""
    ae = abs(e1)
    pos = ae > 0.0
    ex = exp_v(alpha * la)
    q_1mal = ae / ex
    p_al = ex if pos else 0.0
    p_1mal = q_1mal if pos else 0.0
    sg = 1.0 if e1 > 0.0 else -1.0
    sg = sg if pos else 0.0
    xp = exp_v(ae * lxi)
    f_in = sg * (a * ae * p_1mal + b * ae * xp)
    fp_in = a * (2.0 - alpha) * p_1mal + b * xp * (1.0 + ae * lxi)
    f_out = sg * p_1mal
    fp_out = (1.0 - alpha) * p_1mal / ae
    inside = ae <= xi
    f = f_in if inside else f_out
    fp = fp_in if inside else fp_out
    s = e2 + c * (f + sg * ae * p_al)
    u_pre = -phi - c * (fp + (1.0 + alpha) * p_al) * e2
    return u_pre, s


@njit(cache=True, inline="always")
def _sig_from_log(x, lx, p):
    """:func:`closed_loop.sig` ``(x, p)`` with selects, ``lx = ln|x|`` given (``|x|^p`` as
    ``exp(p lx)``, a few ulp of libm's ``pow``)."""
    pw = exp_v(p * lx)
    npw = -pw
    v = pw if x > 0.0 else npw
    return v if (x > 0.0) | (x < 0.0) else 0.0


@njit(cache=True, error_model="numpy")   # inlined by LLVM: _LLVM_INLINED
def _plant_v(y0, y1, y2, y3, tau, d, K, J_m, J_l, Mgl):
    """:func:`closed_loop._plant_rhs` (``sin`` as :func:`sincos_v`): the 4 derivatives."""
    spring = K * (y2 - y0)
    sn, _ = sincos_v(y0)
    return y1, (spring - Mgl * sn) / J_l, y3, (tau + d - spring) / J_m


@njit(cache=True, error_model="numpy")   # inlined by LLVM: _LLVM_INLINED
def _code(v, bound, rest):
    """:func:`closed_loop._check_state` for one component: 1 (non-finite), 2 (past
    ``bound``) or ``rest`` (the code of the following components)."""
    av = abs(v)
    c = 2.0 if av > bound else rest
    return c if av < math.inf else 1.0


@njit(cache=True, error_model="numpy")   # inlined by LLVM: _LLVM_INLINED
def _plan_position(t, refc, refs):
    """The plan ``r(t)`` itself (no eq. 18 term): the envelope's ``q_d``."""
    if t < 0.0:
        return refs[1]
    if t > refs[0]:
        return refs[2]
    return refs[1] + refs[4] * _horner(refc, 0, t / refs[0])


# ---------------------------------------------------------------------------------------
# rows of the per-block work array (row v of W lanes at [v*W, v*W + W))
# ---------------------------------------------------------------------------------------
(_Y0, _Y1, _Y2, _Y3, _Y4,
 _PK, _PJM, _PJL, _PMGL, _KR, _JMH,
 _TSTEP, _ASTEP, _ASIN, _WSIN, _PHSIN, _ANOISE, _W0, _DW, _ENV1, _ENV2,
 _TAU, _D, _ZD, _WR, _WI, _W2R, _W2I, _ER, _EI, _OR, _OI,
 _EMAX, _EMIN, _PEAK, _MAXE, _JLAST, _IAE, _IAEC, _CH, _CHC, _TAUP, _AE0, _AEN,
 _ST, _TFAIL, _NRHS, _ALIVE,
 _ERR1, _ERR2, _PHI, _LA, _LS, _SV, _UPRE,
 _KA0, _KA1, _KA2, _KA3, _KB0, _KB1, _KB2, _KB3, _KC0, _KC1, _KC2, _KC3) = range(67)
_NROWS = 67


#: lanes per block of the functions below (a compile-time constant: module global)
W = LANES


@njit(cache=True, error_model="numpy")   # IEEE division: no zero-division branch
def _block_kernel(b0, kind, plants, refc, refs, gains, dists, step_times, y0s, t0, ts, substeps,
          n_samples, t_f, tol, bound, out_m, status, t_fail, n_rhs):
    B = plants.shape[0]
    S = np.zeros(_NROWS * W)
    ncol = dists.shape[1]
    M = (ncol - _COMB_HEAD) // 2 if ncol > _COMB_HEAD else 0
    PH = np.zeros(2 * M * W + 1)          # cos φ_k rows 0..M-1, sin φ_k rows M..2M-1
    dt = ts / substeps
    dt6 = dt / 6.0
    # -------- load the lanes (idle lanes of a ragged block repeat the last run)
    qd0 = _plan_position(t0, refc, refs)
    for l in range(W):
        src = b0 + l
        src = src if src < B else B - 1
        for i in range(5):
            S[(_Y0 + i) * W + l] = y0s[src, i]
        S[_PK * W + l] = plants[src, 0]
        S[_PJM * W + l] = plants[src, 1]
        S[_PJL * W + l] = plants[src, 2]
        S[_PMGL * W + l] = plants[src, 3]
        S[_KR * W + l] = plants[src, 4] / plants[src, 5]
        S[_JMH * W + l] = plants[src, 5]
        S[_TSTEP * W + l] = step_times[src]
        S[_ASTEP * W + l] = dists[src, 0]
        S[_ASIN * W + l] = dists[src, 2]
        S[_WSIN * W + l] = dists[src, 3]
        S[_PHSIN * W + l] = dists[src, 4]
        S[_ANOISE * W + l] = dists[src, 5]
        S[_W0 * W + l] = dists[src, 6]
        S[_DW * W + l] = dists[src, 7]
        m_row = int(dists[src, 8])
        m_row = m_row if m_row < M else M
        for k in range(m_row):
            PH[k * W + l] = dists[src, _COMB_HEAD + k]
            PH[(M + k) * W + l] = dists[src, _COMB_HEAD + m_row + k]
        S[_ENV1 * W + l] = math.pi + abs(y0s[src, 0] - qd0)
        S[_ENV2 * W + l] = math.pi + abs(y0s[src, 0] - y0s[src, 2])
        S[_EMAX * W + l] = -np.inf
        S[_EMIN * W + l] = np.inf
        S[_JLAST * W + l] = -1.0
        S[_ALIVE * W + l] = 1.0
    g1 = gains[1]
    g2 = gains[2]
    g3 = gains[3]
    g4 = gains[4]
    g5 = gains[5]
    g6 = gains[6]
    g7 = gains[7]
    g8 = gains[8]
    # the comb's Horner chains (closed_loop.comb_disturbance): top indices
    ke = M - 1 if (M - 1) % 2 == 0 else M - 2
    ko = M - 1 if (M - 1) % 2 == 1 else M - 2
    n_ch = 0
    prev_after = False
    n_alive = W
    for k in range(n_samples + 1):
        t = t0 + dt * (k * substeps)
        r, rd, rdd = reference_eval(t, refc, refs)
        qd = _plan_position(t, refc, refs)
        after = t >= t_f
        first = k == 0
        last = k == n_samples
        pair = (k > 0) and prev_after
        if pair:
            n_ch += 1
        # ---- disturbance d(t_k): step, sinusoid, and the comb's head
        for l in range(W):
            ast = S[_ASTEP * W + l]
            d = ast if t >= S[_TSTEP * W + l] else 0.0
            sn1, _c1 = sincos_v(S[_WSIN * W + l] * t + S[_PHSIN * W + l])
            d = d + S[_ASIN * W + l] * sn1
            S[_D * W + l] = d
            wi, wr = sincos_v(S[_DW * W + l] * t)
            S[_WR * W + l] = wr
            S[_WI * W + l] = wi
            S[_W2R * W + l] = wr * wr - wi * wi
            S[_W2I * W + l] = 2.0 * wr * wi
        if M > 0:
            # rows of PH as slices: an index l >= 0 needs no wraparound, so the lane
            # loops vectorise (j * W + l with a signed j does not)
            pr = PH[ke * W:(ke + 1) * W]
            pi = PH[(M + ke) * W:(M + ke + 1) * W]
            for l in range(W):
                S[_ER * W + l] = pr[l]
                S[_EI * W + l] = pi[l]
            if ko >= 1:
                pr = PH[ko * W:(ko + 1) * W]
                pi = PH[(M + ko) * W:(M + ko + 1) * W]
                for l in range(W):
                    S[_OR * W + l] = pr[l]
                    S[_OI * W + l] = pi[l]
            j = ke - 2
            while j >= 0:
                pr = PH[j * W:(j + 1) * W]
                pi = PH[(M + j) * W:(M + j + 1) * W]
                for l in range(W):
                    er = S[_ER * W + l]
                    ei = S[_EI * W + l]
                    w2r = S[_W2R * W + l]
                    w2i = S[_W2I * W + l]
                    S[_ER * W + l] = er * w2r - ei * w2i + pr[l]
                    S[_EI * W + l] = er * w2i + ei * w2r + pi[l]
                j -= 2
            j = ko - 2
            while j >= 1:
                pr = PH[j * W:(j + 1) * W]
                pi = PH[(M + j) * W:(M + j + 1) * W]
                for l in range(W):
                    orr = S[_OR * W + l]
                    oi = S[_OI * W + l]
                    w2r = S[_W2R * W + l]
                    w2i = S[_W2I * W + l]
                    S[_OR * W + l] = orr * w2r - oi * w2i + pr[l]
                    S[_OI * W + l] = orr * w2i + oi * w2r + pi[l]
                j -= 2
            for l in range(W):
                wr = S[_WR * W + l]
                wi = S[_WI * W + l]
                orr = S[_OR * W + l]
                oi = S[_OI * W + l]
                sr = S[_ER * W + l] + (orr * wr - oi * wi)
                si = S[_EI * W + l] + (orr * wi + oi * wr)
                s0, c0 = sincos_v(S[_W0 * W + l] * t)
                S[_D * W + l] = S[_D * W + l] + S[_ANOISE * W + l] * (c0 * si + s0 * sr)
        # ---- the law at t_k (runtime kind: one branch per law, one specialisation).
        # Each transcendental stage is its own short lane loop (rows in between), so
        # that the out-of-order core overlaps the lanes' dependency chains.
        if kind == KIND_FIXED_TIME:
            for l in range(W):
                y0 = S[_Y0 * W + l]
                y2 = S[_Y2 * W + l]
                e1 = r - y2
                S[_ERR1 * W + l] = e1
                S[_ERR2 * W + l] = rd - S[_Y3 * W + l]
                S[_PHI * W + l] = S[_KR * W + l] * (y2 - y0) + rdd
                ae = abs(e1)
                S[_LA * W + l] = log_v(ae if ae > 0.0 else 1.0)
            for l in range(W):
                u_pre, sv = _fixed_time_mid(S[_ERR1 * W + l], S[_ERR2 * W + l],
                                            S[_PHI * W + l], S[_LA * W + l], g1, g2, g3,
                                            g4, g5, g8)
                S[_UPRE * W + l] = u_pre
                S[_SV * W + l] = sv
                as_ = abs(sv)
                S[_LS * W + l] = log_v(as_ if as_ > 0.0 else 1.0)
            for l in range(W):
                sv = S[_SV * W + l]
                as_ = abs(sv)
                ps = exp_v(g6 * S[_LS * W + l])
                rs = (1.0 if sv > 0.0 else -1.0) * (as_ * ps + as_ / ps)
                reach = rs if as_ > 0.0 else 0.0
                u = S[_UPRE * W + l] - g7 * reach
                S[_TAU * W + l] = -S[_JMH * W + l] * u
                S[_ZD * W + l] = 0.0
        else:
            for l in range(W):
                y0 = S[_Y0 * W + l]
                y2 = S[_Y2 * W + l]
                e1 = r - y2
                e2 = rd - S[_Y3 * W + l]
                S[_ERR1 * W + l] = e1
                S[_ERR2 * W + l] = e2
                S[_PHI * W + l] = S[_KR * W + l] * (y2 - y0) + rdd
                a1 = abs(e1)
                a2 = abs(e2)
                S[_LA * W + l] = log_v(a1 if a1 > 0.0 else 1.0)
                S[_LS * W + l] = log_v(a2 if a2 > 0.0 else 1.0)
            for l in range(W):
                e1 = S[_ERR1 * W + l]
                e2 = S[_ERR2 * W + l]
                zd = (g1 * _sig_from_log(e1, S[_LA * W + l], g3)
                      + g2 * _sig_from_log(e2, S[_LS * W + l], g4))
                sv = e2 + S[_Y4 * W + l]
                u = -S[_PHI * W + l] - zd - g5 * tanh_v(0.5 * g7 * sv) - g6 * sv
                S[_TAU * W + l] = -S[_JMH * W + l] * u
                S[_ZD * W + l] = zd
        # ---- checks at the sample (state, torque, envelope) and the metrics
        for l in range(W):
            y0 = S[_Y0 * W + l]
            y1 = S[_Y1 * W + l]
            y2 = S[_Y2 * W + l]
            y3 = S[_Y3 * W + l]
            y4 = S[_Y4 * W + l]
            tau = S[_TAU * W + l]
            alive = S[_ALIVE * W + l] != 0.0
            # closed_loop._check_state: the first bad component decides the code
            c0 = _code(y0, bound, _code(y1, bound, _code(y2, bound, _code(
                y3, bound, _code(y4, bound, 0.0)))))
            tbad = not (abs(tau) < math.inf)
            c0 = c0 if c0 != 0.0 else (1.0 if tbad else 0.0)
            env = (abs(y0 - qd) > S[_ENV1 * W + l]) | (abs(y0 - y2) > S[_ENV2 * W + l])
            c0 = c0 if c0 != 0.0 else (2.0 if env else 0.0)
            newfail = alive & (c0 != 0.0)
            st_old = S[_ST * W + l]
            tf_old = S[_TFAIL * W + l]
            al_old = S[_ALIVE * W + l]
            S[_ST * W + l] = c0 if newfail else st_old
            S[_TFAIL * W + l] = t if newfail else tf_old
            S[_NRHS * W + l] = S[_NRHS * W + l] + (1.0 if alive else 0.0)
            S[_ALIVE * W + l] = 0.0 if newfail else al_old
            # metrics (folded for every lane; a failed lane's are discarded)
            E = y0 - y2
            emax = S[_EMAX * W + l]
            emin = S[_EMIN * W + l]
            emax2 = E if E > emax else emax
            emin2 = E if E < emin else emin
            S[_EMAX * W + l] = emax2 if after else emax
            S[_EMIN * W + l] = emin2 if after else emin
            at = abs(tau)
            pk = S[_PEAK * W + l]
            S[_PEAK * W + l] = at if at > pk else pk
            ae = abs(r - y2)
            mx = S[_MAXE * W + l]
            S[_MAXE * W + l] = ae if ae > mx else mx
            jl_old = S[_JLAST * W + l]
            S[_JLAST * W + l] = float(k) if ae >= tol else jl_old
            # compensated (Kahan) sums: |e1| (trapezoid) and Δτ² (chattering)
            sm = S[_IAE * W + l]
            yk = ae - S[_IAEC * W + l]
            tk = sm + yk
            S[_IAEC * W + l] = (tk - sm) - yk
            S[_IAE * W + l] = tk
            ae0_old = S[_AE0 * W + l]
            S[_AE0 * W + l] = ae if first else ae0_old
            S[_AEN * W + l] = ae
            dtau = tau - S[_TAUP * W + l]
            sm = S[_CH * W + l]
            yk = dtau * dtau - S[_CHC * W + l]
            tk = sm + yk
            chc_old = S[_CHC * W + l]
            chc_new = (tk - sm) - yk
            S[_CHC * W + l] = chc_new if pair else chc_old
            S[_CH * W + l] = tk if pair else sm
            S[_TAUP * W + l] = tau
        prev_after = after
        n_alive = 0
        for l in range(W):
            n_alive += 1 if S[_ALIVE * W + l] != 0.0 else 0
        if last or n_alive == 0:
            break
        # ---- the plant over the substeps (τ, d held; z advanced by dt·ż(t_k)); one
        # lane loop per RK4 stage, the stage derivatives in rows
        for sub in range(substeps):
            inner = sub < substeps - 1     # an end that is not a sample instant
            ti = t0 + dt * (k * substeps + sub + 1)
            for l in range(W):
                y1 = S[_Y1 * W + l]
                y3 = S[_Y3 * W + l]
                a0, a1, a2, a3 = _plant_v(S[_Y0 * W + l], y1, S[_Y2 * W + l], y3,
                                          S[_TAU * W + l], S[_D * W + l], S[_PK * W + l],
                                          S[_PJM * W + l], S[_PJL * W + l],
                                          S[_PMGL * W + l])
                S[_KA0 * W + l] = a0
                S[_KA1 * W + l] = a1
                S[_KA2 * W + l] = a2
                S[_KA3 * W + l] = a3
            for l in range(W):
                b0_, b1, b2, b3 = _plant_v(
                    S[_Y0 * W + l] + 0.5 * dt * S[_KA0 * W + l],
                    S[_Y1 * W + l] + 0.5 * dt * S[_KA1 * W + l],
                    S[_Y2 * W + l] + 0.5 * dt * S[_KA2 * W + l],
                    S[_Y3 * W + l] + 0.5 * dt * S[_KA3 * W + l],
                    S[_TAU * W + l], S[_D * W + l], S[_PK * W + l], S[_PJM * W + l],
                    S[_PJL * W + l], S[_PMGL * W + l])
                S[_KB0 * W + l] = b0_
                S[_KB1 * W + l] = b1
                S[_KB2 * W + l] = b2
                S[_KB3 * W + l] = b3
            for l in range(W):
                c0_, c1_, c2_, c3_ = _plant_v(
                    S[_Y0 * W + l] + 0.5 * dt * S[_KB0 * W + l],
                    S[_Y1 * W + l] + 0.5 * dt * S[_KB1 * W + l],
                    S[_Y2 * W + l] + 0.5 * dt * S[_KB2 * W + l],
                    S[_Y3 * W + l] + 0.5 * dt * S[_KB3 * W + l],
                    S[_TAU * W + l], S[_D * W + l], S[_PK * W + l], S[_PJM * W + l],
                    S[_PJL * W + l], S[_PMGL * W + l])
                S[_KC0 * W + l] = c0_
                S[_KC1 * W + l] = c1_
                S[_KC2 * W + l] = c2_
                S[_KC3 * W + l] = c3_
            for l in range(W):
                y0 = S[_Y0 * W + l]
                y1 = S[_Y1 * W + l]
                y2 = S[_Y2 * W + l]
                y3 = S[_Y3 * W + l]
                y4 = S[_Y4 * W + l]
                c0_ = S[_KC0 * W + l]
                c1_ = S[_KC1 * W + l]
                c2_ = S[_KC2 * W + l]
                c3_ = S[_KC3 * W + l]
                d0, d1, d2, d3 = _plant_v(y0 + dt * c0_, y1 + dt * c1_, y2 + dt * c2_,
                                          y3 + dt * c3_, S[_TAU * W + l], S[_D * W + l],
                                          S[_PK * W + l], S[_PJM * W + l],
                                          S[_PJL * W + l], S[_PMGL * W + l])
                n0 = y0 + dt6 * (S[_KA0 * W + l] + 2.0 * (S[_KB0 * W + l] + c0_) + d0)
                n1 = y1 + dt6 * (S[_KA1 * W + l] + 2.0 * (S[_KB1 * W + l] + c1_) + d1)
                n2 = y2 + dt6 * (S[_KA2 * W + l] + 2.0 * (S[_KB2 * W + l] + c2_) + d2)
                n3 = y3 + dt6 * (S[_KA3 * W + l] + 2.0 * (S[_KB3 * W + l] + c3_) + d3)
                n4 = y4 + dt * S[_ZD * W + l]
                alive = S[_ALIVE * W + l] != 0.0
                c0 = _code(n0, bound, _code(n1, bound, _code(n2, bound, _code(
                    n3, bound, _code(n4, bound, 0.0)))))
                newfail = alive & inner & (c0 != 0.0)
                st_old = S[_ST * W + l]
                tf_old = S[_TFAIL * W + l]
                al_old = S[_ALIVE * W + l]
                S[_ST * W + l] = c0 if newfail else st_old
                S[_TFAIL * W + l] = ti if newfail else tf_old
                S[_ALIVE * W + l] = 0.0 if newfail else al_old
                S[_Y0 * W + l] = n0 if alive else y0
                S[_Y1 * W + l] = n1 if alive else y1
                S[_Y2 * W + l] = n2 if alive else y2
                S[_Y3 * W + l] = n3 if alive else y3
                S[_Y4 * W + l] = n4 if alive else y4
    # -------- write back the block's runs
    t_end = t0 + (n_samples * substeps) * dt
    for l in range(W):
        row = b0 + l
        if row >= B:
            break
        st = int(S[_ST * W + l])
        status[row] = st
        t_fail[row] = S[_TFAIL * W + l] if st != STATUS_OK else t_end
        n_rhs[row] = int(S[_NRHS * W + l])
        if st != STATUS_OK:
            for i in range(out_m.shape[1]):
                out_m[row, i] = np.nan
            continue
        emax = S[_EMAX * W + l]
        emin = S[_EMIN * W + l]
        out_m[row, 0] = 0.5 * (emax - emin) if emax >= emin else np.nan
        jl = int(S[_JLAST * W + l])
        out_m[row, 1] = (t0 + dt * ((jl + 1) * substeps) if jl < n_samples
                         else np.nan)
        out_m[row, 2] = S[_PEAK * W + l]
        out_m[row, 3] = S[_MAXE * W + l]
        out_m[row, 4] = ts * (S[_IAE * W + l]
                              - (S[_AE0 * W + l] + S[_AEN * W + l]) / 2.0)
        out_m[row, 5] = math.sqrt(S[_CH * W + l] / n_ch) if n_ch > 0 else np.nan

@njit(cache=True, parallel=True)
def study_zoh_batch_lanes(plants, refc, refs, gains, dists, step_times, y0s, t0, ts, substeps,
          n_samples, t_f, tol, bound, out_m, status, t_fail, n_rhs):
    """Per-run metrics of the sampled single joint, :data:`LANES` runs in lockstep.

    Arguments and outputs as ``study_kernels.study_zoh_batch`` (METRICS of
    ``simulate(..., reduce=...)``): ``plants (B,6)``, ``refc (3,m)``, ``refs (5,)``,
    ``gains (9,)``, ``dists (B, 9+2M)`` comb rows of ``study_kernels.pack_comb``,
    ``step_times (B,)``, ``y0s (B,5)``, ``t0``, ``ts`` (sample period), ``substeps`` (RK4
    plant steps per sample, ``dt = ts/substeps``), ``n_samples``, ``t_f``, ``tol``,
    ``bound``; writes ``out_m (B,6)``, ``status (B,)``, ``t_fail (B,)`` and ``n_rhs (B,)``
    (law evaluations, as :func:`closed_loop.rk4_zoh_integrate` counts them).
    """
    kind = KIND_FIXED_TIME if gains[0] == 0.0 else 1
    B = plants.shape[0]
    n_blocks = (B + W - 1) // W
    for ib in prange(n_blocks):
        _block_kernel(ib * W, kind, plants, refc, refs, gains, dists, step_times, y0s, t0,
                      ts, substeps, n_samples, t_f, tol, bound, out_m, status, t_fail, n_rhs)


def make_study_zoh_batch_lanes(width: int):
    """The lanes kernel compiled for ``width`` lanes per block (not cached on disk): the
    code of :data:`study_zoh_batch_lanes` with another ``W``, for measuring
    (benchmarks/lanes.py) and testing. Returns ``(batch, block)``."""
    width = int(width)
    if width < 1:
        raise ValueError(f"lane width must be >= 1, got {width}")
    if width == LANES:
        return study_zoh_batch_lanes, _block_kernel
    g = dict(globals())
    g["W"] = width
    blk = njit(cache=False, error_model="numpy")(
        types_.FunctionType(_block_kernel.py_func.__code__, g, "_block_kernel"))
    g["_block_kernel"] = blk
    bat = njit(cache=False, parallel=True)(
        types_.FunctionType(study_zoh_batch_lanes.py_func.__code__, g, "study_zoh_batch_lanes"))
    return bat, blk

