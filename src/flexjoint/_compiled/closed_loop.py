"""Compiled (numba) closed-loop kernels: plant + reference + controller + integrator.

This module is the *fast path* of the simulator. It integrates the closed loop of the
single-link flexible-joint manipulator (eq. 2) driven by a rest-to-rest polynomial
motor plan (eqs. 19/47/58) and either

* the fixed-time NTSMC of eqs. 49-54 (with the C¹ constants of ``f(e1)``), or
* the finite-time NTSMC of eqs. 59-60 (integral sliding variable, smoothed sign),

with

* fixed-step classical RK4 (``rk4``): the right choice for the finite-time loop, whose
  right-hand side is non-Lipschitz at ``e2 = 0`` (``sig(e2)^0.3``), and
* adaptive Dormand-Prince 5(4) with error control and Shampine's 4th-order dense output
  (``dopri``): the right choice for the fixed-time loop, which is not stiff. The solver
  steps exactly onto the break points of the right-hand side (the jerk jump of the plan at
  ``t = t_f`` and the time of a disturbance step) and restarts there.

Everything is scalar code on a 5-component state ``y = (η, η̇, ϑ, ϑ̇, z)``; ``z`` is the
integral state of the finite-time controller (unused, derivative 0, for the fixed-time one).
The inner functions allocate nothing per step. The law, the plan and the disturbance are
inlined into :func:`closed_loop_rhs` (numba ``inline="always"``), and ``closed_loop_rhs``
itself is inlined at the hot stage loops of the adaptive solvers; the other call sites call
one ordinary copy (:func:`_rhs_call`), which keeps the cold compile time down. A call with the
seven packed arrays costs ~15-30 ns, a sixth of an evaluation: inlining cut the single DOP853
run by ~20 % with bit-identical output. A batch driver runs many independent runs in
parallel (``numba.prange``); each run executes the very same scalar code as a single run, so
a batch run is bit-for-bit the run done alone.

Packed arguments (built by the ``pack_*`` helpers below, validated there)
-------------------------------------------------------------------------
plant : float64[6]
    ``(K, J_m, J_l, Mgl, K̂, Ĵ_m)`` [N·m/rad, kg·m², kg·m², N·m, N·m/rad, kg·m²]: the true
    plant, then the controller's model used in ``φ = (K̂/Ĵ_m)(ϑ − η) + ϑ̃''`` and
    ``τ = −Ĵ_m u`` (equal to the plant's values unless model mismatch is studied).
refc : float64[3, m]
    Ascending coefficients in ``τ = t/t_f`` of the normalised plan ``p(τ)``, ``p'(τ)`` and
    ``p''(τ)``, zero padded; ``ϑ̃ = start + Δ p``, ``ϑ̃' = Δ p'/t_f``, ``ϑ̃'' = Δ p''/t_f²``.
refs : float64[5]
    ``(t_f, start, end, g, Δ)`` [s, rad, rad, 1, rad] with ``Δ = end − start``; the plan is
    held at ``start`` for ``t < 0``
    and at ``end`` for ``t > t_f`` (all derivatives 0 there); ``g = Mgl/K`` switches on the
    gravity-compensated reference of eq. 18 (``g = 0``: track the plan itself, §4.2).
gains : float64[9]
    ``gains[0]`` is the controller kind (0 fixed-time, 1 finite-time). Fixed-time:
    ``(0, α, ξ, a, b, c, α_s, k_s, ln ξ)`` with ``c = π/(2(T_s − T_e)α)``,
    ``k_s = π/(2 T_s α_s)``. Finite-time: ``(1, q1, q2, α1, α2, κ1, κ2, ω, 0)``.
dist : float64[2 + 3n]
    ``(step amplitude [N·m], step time [s], A_1 [N·m], ω_1 [rad/s], φ_1 [rad], ...)``:
    ``d(t) = A_step·[t >= t_step] + Σ A_k sin(ω_k t + φ_k)`` (motor-side torque, eq. 2).

Status codes returned by the integrators: see ``STATUS_MESSAGES``.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import njit, prange

__all__ = [
    "N_STATE",
    "KIND_FIXED_TIME",
    "KIND_FINITE_TIME",
    "STATUS_OK",
    "STATUS_NONFINITE",
    "STATUS_OUT_OF_BOUND",
    "STATUS_MAX_STEPS",
    "STATUS_STEP_UNDERFLOW",
    "STATUS_MESSAGES",
    "QUANTITY_NAMES",
    "sig",
    "smooth_sign",
    "fixed_time_f",
    "fixed_time_law",
    "finite_time_law",
    "reference_eval",
    "disturbance_eval",
    "comb_disturbance",
    "sincos",
    "DIST_DIRECT",
    "DIST_COMB",
    "closed_loop_rhs",
    "closed_loop_rhs_k",
    "rk4_integrate",
    "dopri5_integrate",
    "rk4_batch",
    "rk4_zoh_integrate",
    "rk4_zoh_batch",
    "dopri5_batch",
    "dop853_integrate",
    "dop853_batch",
    "aux_eval",
    "dop853_rms5_norm",
    "dop853_rms5_batch",
    "DOP853_NORM_HAIRER",
    "DOP853_NORM_RMS5",
]

N_STATE = 5
KIND_FIXED_TIME = 0
KIND_FINITE_TIME = 1

STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_OUT_OF_BOUND = 2
STATUS_MAX_STEPS = 3
STATUS_STEP_UNDERFLOW = 4

STATUS_MESSAGES = {
    STATUS_OK: "ok",
    STATUS_NONFINITE: "a state or the control torque became non-finite",
    STATUS_OUT_OF_BOUND: "a state exceeded the divergence bound",
    STATUS_MAX_STEPS: "the adaptive solver exceeded max_steps",
    STATUS_STEP_UNDERFLOW: "the adaptive step size underflowed (stiff or discontinuous loop)",
}

#: index of the offending quantity reported by a failed run
QUANTITY_NAMES = ("eta", "eta_dot", "theta", "theta_dot", "z", "tau", "step size")


# ---------------------------------------------------------------------------------------
# scalar building blocks (single source of truth for the compiled path)
# ---------------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def sig(x, p):
    """Signed power ``|x|**p * sign(x)`` (same formula as :func:`flexjoint._math.sig`)."""
    if x > 0.0:
        return x**p
    if x < 0.0:
        return -((-x) ** p)
    return 0.0


@njit(cache=True, inline="always")
def smooth_sign(s, omega):
    """Smoothed sign of eq. 59, ``tanh(ω s / 2)`` (same as :func:`flexjoint._math.smooth_sign`)."""
    return math.tanh(0.5 * omega * s)


@njit(cache=True, inline="always")
def fixed_time_f(e1, alpha, xi, a, b):
    """``f(e1)`` of eq. 50 and its derivative ``df/de1`` (eq. 51 without the factor e2).

    Inside ``|e1| <= ξ``: ``f = a sig(e1)^{2−α} + b e1 ξ^{|e1|}``; outside ``sig(e1)^{1−α}``.
    Returns ``(f, df/de1)``.
    """
    ae = abs(e1)
    if ae <= xi:
        xp = xi**ae
        f = a * sig(e1, 2.0 - alpha) + b * e1 * xp
        fp = a * (2.0 - alpha) * ae ** (1.0 - alpha) + b * xp * (1.0 + ae * math.log(xi))
    else:
        f = sig(e1, 1.0 - alpha)
        fp = (1.0 - alpha) * ae ** (-alpha)
    return f, fp


@njit(cache=True, inline="always")
def fixed_time_law(e1, e2, phi, alpha, xi, a, b, c, alpha_s, k_s, lxi):
    """Fixed-time NTSMC: sliding variable (eq. 49) and control ``u`` (eq. 54).

    ``s = e2 + c (f(e1) + sig(e1)^{1+α})`` with ``c = π/(2(T_s − T_e)α)`` (sign-corrected:
    the paper writes ``T_e − T_s``), ``u = −φ − c (f'(e1) e2 + (1+α)|e1|^α e2)
    − k_s (sig(s)^{1+α_s} + sig(s)^{1−α_s})``, ``lxi = ln ξ``. Returns ``(u, s)``;
    ``τ = −J_m u``.

    The fractional powers are built from one power per argument (``|e1|^{1−α} = |e1|/|e1|^α``,
    ``|s|^{1±α_s} = |s|·|s|^{±α_s}``): 2 logarithms and 3 exponentials per call instead of 7
    ``pow`` calls. The result equals the numpy reference to rounding (tested).
    """
    ae = abs(e1)
    if ae > 0.0:
        p_al = math.exp(alpha * math.log(ae))   # |e1|^α
        p_1mal = ae / p_al                      # |e1|^{1-α}
        sg = 1.0 if e1 > 0.0 else -1.0
    else:
        p_al = 0.0
        p_1mal = 0.0
        sg = 0.0
    if ae <= xi:
        xp = math.exp(ae * lxi)                 # ξ^{|e1|}
        f = sg * (a * ae * p_1mal + b * ae * xp)
        fp = a * (2.0 - alpha) * p_1mal + b * xp * (1.0 + ae * lxi)
    else:
        f = sg * p_1mal
        fp = (1.0 - alpha) * p_1mal / ae        # (1-α)|e1|^{-α}
    s = e2 + c * (f + sg * ae * p_al)
    as_ = abs(s)
    if as_ > 0.0:
        ps = math.exp(alpha_s * math.log(as_))  # |s|^{α_s}
        reach = (1.0 if s > 0.0 else -1.0) * (as_ * ps + as_ / ps)
    else:
        reach = 0.0
    u = -phi - c * (fp + (1.0 + alpha) * p_al) * e2 - k_s * reach
    return u, s


@njit(cache=True, inline="always")
def finite_time_law(e1, e2, z, phi, q1, q2, a1, a2, k1, k2, omega):
    """Finite-time NTSMC of eq. 59: returns ``(u, s, dz/dt)``.

    ``z' = q1 sig(e1)^{α1} + q2 sig(e2)^{α2}``, ``s = e2 + z``,
    ``u = −φ − z' − κ1 tanh(ω s/2) − κ2 s``.
    """
    zd = q1 * sig(e1, a1) + q2 * sig(e2, a2)
    s = e2 + z
    u = -phi - zd - k1 * smooth_sign(s, omega) - k2 * s
    return u, s, zd


@njit(cache=True, inline="always")
def _horner(c, row, x):
    acc = 0.0
    for k in range(c.shape[1] - 1, -1, -1):
        acc = acc * x + c[row, k]
    return acc


@njit(cache=True, inline="always")
def reference_eval(t, refc, refs):
    """Tracked motor reference ``(ϑ̃, ϑ̃', ϑ̃'')`` at ``t`` [rad, rad/s, rad/s²].

    The plan ``r(t)`` is held at ``start`` for ``t < 0`` and at ``end`` for ``t > t_f``. If
    ``g = refs[3] != 0`` the tracked reference is ``r + g sin r`` (eq. 18 gravity
    compensation, ``g = Mgl/K``) with derivatives ``ṙ(1 + g cos r)`` and
    ``r̈(1 + g cos r) − g ṙ² sin r``.
    """
    t_f = refs[0]
    if t < 0.0:
        r = refs[1]
        rd = 0.0
        rdd = 0.0
    elif t > t_f:
        r = refs[2]
        rd = 0.0
        rdd = 0.0
    else:
        # same operations, in the same order, as PolynomialTrajectory._evaluate_impl (numpy's
        # polyval is Horner): e1 must agree bit for bit, because sig(e1)^0.2 of the
        # finite-time law magnifies a 1-ulp difference of e1 near 0 into ~1e-3.
        tau = t / t_f
        amp = refs[4]
        r = refs[1] + amp * _horner(refc, 0, tau)
        rd = amp * _horner(refc, 1, tau) / t_f
        rdd = amp * _horner(refc, 2, tau) / (t_f**2)
    g = refs[3]
    if g != 0.0:
        sn = math.sin(r)
        cs = math.cos(r)
        return r + g * sn, rd * (1.0 + g * cs), rdd * (1.0 + g * cs) - g * sn * rd * rd
    return r, rd, rdd


@njit(cache=True, inline="always")
def disturbance_eval(t, dist, step_on):
    """Motor-side disturbance torque [N·m]; the step is applied iff ``step_on``."""
    d = dist[0] if step_on else 0.0
    n = (dist.shape[0] - 2) // 3
    for k in range(n):
        amp = dist[2 + 3 * k]
        if amp != 0.0:
            d += amp * math.sin(dist[3 + 3 * k] * t + dist[4 + 3 * k])
    return d


#: disturbance row formats (``dkind`` of the adaptive integrators)
DIST_DIRECT = 0     #: ``(2 + 3n,)`` rows of :func:`disturbance_eval` (direct sines)
DIST_COMB = 1       #: ``(9 + 2m,)`` study rows of :func:`comb_disturbance`
_COMB_HEAD = 9


# sin/cos kernels of fdlibm (k_sin.c, k_cos.c) on |y| <= π/4, argument reduced by π/2 in two
# parts (e_rem_pio2.c's medium case; the first part has 33 bits, so n·PIO2_1 is exact for
# |n| < 2^20, i.e. |x| < 1.6e6 rad)
_INV_PIO2 = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e+00
_PIO2_1T = 6.07710050650619224932e-11
_S1, _S2, _S3, _S4, _S5, _S6 = (
    -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04,
    2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10)
_C1, _C2, _C3, _C4, _C5, _C6 = (
    4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05,
    -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11)


@njit(cache=True, inline="always")
def sincos(x):
    """``(sin x, cos x)`` together, for ``|x| < 1e6`` rad (the comb's phases).

    fdlibm's polynomial kernels after a two-part reduction by π/2: within 1.1e-16 of
    ``math.sin``/``math.cos`` (1 ulp at 1; tested on [-2000, 2000] rad) at about half the
    cost of the two libm calls. Only the study disturbance (:func:`comb_disturbance`) uses
    it; ``simulate``'s kernels keep ``math.sin``.
    """
    n = math.floor(x * _INV_PIO2 + 0.5)
    y = (x - n * _PIO2_1) - n * _PIO2_1T
    z = y * y
    r = _S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))
    sn = y + (z * y) * (_S1 + z * r)
    hz = 0.5 * z
    w = 1.0 - hz
    cs = w + (((1.0 - w) - hz)
              + z * (z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))))
    q = int(n) & 3
    if q == 0:
        return sn, cs
    if q == 1:
        return cs, -sn
    if q == 2:
        return -sn, -cs
    return -cs, sn


@njit(cache=True)
def comb_disturbance(t, dist, step_on):
    """Motor-side disturbance [N·m] of a packed study row at ``t`` (step on iff ``step_on``).

    Row ``(A_step, t_step, A_sin, ω_sin, φ_sin, A_noise, ω_0, Δω, m, cos φ_0..φ_{m-1},
    sin φ_0..φ_{m-1})`` (built by :func:`flexjoint._compiled.study_kernels.pack_comb`): a
    step, one sinusoid and ``m`` equal-amplitude sinusoids on equally spaced frequencies
    ``ω_k = ω_0 + k Δω``, whose sum is ``A Im(e^{iω_0 t} Σ_k P_k w^k)`` with
    ``P_k = e^{iφ_k}`` and ``w = e^{iΔω t}``. ``Σ_k P_k w^k`` is summed as two interleaved
    Horner chains in ``w²`` (even and odd ``k``), which halves the dependency chain of the
    loop; ``e^{iω_0 t}`` and ``w`` come from :func:`sincos` (the single sinusoid from
    ``math.sin``, as :func:`disturbance_eval`, so a row without noise gives its value bit
    for bit). Equal to the direct sum to ~1e-13 N·m over 6 s (tested).
    """
    d = dist[0] if step_on else 0.0
    a = dist[2]
    if a != 0.0:
        d += a * math.sin(dist[3] * t + dist[4])
    an = dist[5]
    m = int(dist[8])
    if an != 0.0 and m > 0:
        wi, wr = sincos(dist[7] * t)
        w2r = wr * wr - wi * wi
        w2i = 2.0 * wr * wi
        c = _COMB_HEAD
        # even chain: k = 2j (j = 0..(m-1)//2), odd chain: k = 2j + 1
        ke = m - 1 if (m - 1) % 2 == 0 else m - 2
        er = dist[c + ke]
        ei = dist[c + m + ke]
        ko = m - 1 if (m - 1) % 2 == 1 else m - 2
        if ko >= 1:
            orr = dist[c + ko]
            oi = dist[c + m + ko]
        else:
            orr = 0.0
            oi = 0.0
        k = ke - 2
        while k >= 0:
            nr = er * w2r - ei * w2i + dist[c + k]
            ei = er * w2i + ei * w2r + dist[c + m + k]
            er = nr
            k -= 2
        k = ko - 2
        while k >= 1:
            nr = orr * w2r - oi * w2i + dist[c + k]
            oi = orr * w2i + oi * w2r + dist[c + m + k]
            orr = nr
            k -= 2
        sr = er + (orr * wr - oi * wi)
        si = ei + (orr * wi + oi * wr)
        s0, c0 = sincos(dist[6] * t)
        d += an * (c0 * si + s0 * sr)
    return d


@njit(cache=True, inline="always")
def disturbance_any(t, dist, step_on, dkind):
    """:func:`disturbance_eval` (``dkind = DIST_DIRECT``) or :func:`comb_disturbance`."""
    if dkind == DIST_COMB:
        return comb_disturbance(t, dist, step_on)
    return disturbance_eval(t, dist, step_on)


@njit(cache=True, inline="always")
def closed_loop_rhs_k(kind, kr, t, y, dy, plant, refc, refs, gains, dist, step_on, dkind):
    """:func:`closed_loop_rhs` for the law ``kind`` with ``kr = plant[4] / plant[5]`` given.

    The same operations in the same order (bit for bit the same values): the hot stage
    loop of :func:`dop853_integrate` calls it with a literal ``kind`` (the other law is not
    compiled into the stage chain) and ``K̂/Ĵ_m`` divided once per run.
    """
    K = plant[0]
    J_m = plant[1]
    J_l = plant[2]
    Mgl = plant[3]
    r, rd, rdd = reference_eval(t, refc, refs)
    x1 = y[0]
    x3 = y[2]
    e1 = r - x3
    e2 = rd - y[3]
    spring = K * (x3 - x1)
    phi = kr * (x3 - x1) + rdd     # the controller's (nominal) model
    if kind == KIND_FIXED_TIME:
        u, s = fixed_time_law(e1, e2, phi, gains[1], gains[2], gains[3], gains[4], gains[5],
                              gains[6], gains[7], gains[8])
        zd = 0.0
    else:
        u, s, zd = finite_time_law(e1, e2, y[4], phi, gains[1], gains[2], gains[3], gains[4],
                                   gains[5], gains[6], gains[7])
    tau = -plant[5] * u
    d = disturbance_any(t, dist, step_on, dkind)
    dy[0] = y[1]
    dy[1] = (spring - Mgl * math.sin(x1)) / J_l
    dy[2] = y[3]
    dy[3] = (tau + d - spring) / J_m
    dy[4] = zd
    return tau, s, e1, e2


@njit(cache=True, inline="always")
def closed_loop_rhs(t, y, dy, plant, refc, refs, gains, dist, step_on, dkind=DIST_DIRECT):
    """Closed-loop right-hand side; writes ``dy`` and returns ``(τ, s, e1, e2)``.

    Plant eq. 2, errors eq. 3 and 5 (``e1 = ϑ̃ − ϑ``, ``e2 = ϑ̃' − ϑ̇``,
    ``φ = (K̂/Ĵ_m)(ϑ − η) + ϑ̃''``), control ``τ = −Ĵ_m u`` (hats: controller's model).
    ``dkind`` is the format of ``dist`` (:data:`DIST_DIRECT` or :data:`DIST_COMB`). The law
    is ``gains[0]`` (0 fixed-time, 1 finite-time; see :func:`closed_loop_rhs_k`).
    """
    kind = KIND_FIXED_TIME if gains[0] == 0.0 else KIND_FINITE_TIME
    return closed_loop_rhs_k(kind, plant[4] / plant[5], t, y, dy, plant, refc, refs, gains,
                             dist, step_on, dkind)


@njit(cache=True)
def _rhs_call(t, y, dy, plant, refc, refs, gains, dist, step_on, dkind=DIST_DIRECT):
    """:func:`closed_loop_rhs` as an ordinary (not inlined) call.

    ``closed_loop_rhs`` is inlined (numba IR) into the integrators' hot stage loops; the
    infrequent call sites (start, restarts, outputs, the last stage) call this one copy
    instead, which keeps the compile time near that of the plain calls.
    """
    return closed_loop_rhs(t, y, dy, plant, refc, refs, gains, dist, step_on, dkind)


@njit(cache=True)
def _check_state(y, tau, bound):
    """Return (status, quantity index) for a state / torque."""
    for i in range(N_STATE):
        v = y[i]
        if not math.isfinite(v):
            return STATUS_NONFINITE, i
        if abs(v) > bound:
            return STATUS_OUT_OF_BOUND, i
    if not math.isfinite(tau):
        return STATUS_NONFINITE, 5
    return STATUS_OK, -1


# ---------------------------------------------------------------------------------------
# fixed-step RK4
# ---------------------------------------------------------------------------------------
@njit(cache=True)
def rk4_integrate(plant, refc, refs, gains, dist, step_time, y0, t0, dt, n_steps, keep,
                  bound, out_y, out_aux):
    """Classical RK4 with constant step ``dt`` from ``t0`` for ``n_steps`` steps.

    The control law is evaluated at every stage (continuous-time closed loop), exactly as the
    numpy reference backend ``"rk4"`` of :func:`flexjoint.simulate` does: stage times are
    ``t0 + (dt/2)·i`` (``i = 2k, 2k+1, 2k+2``). The grid points ``k`` listed in ``keep``
    (ascending step indices) are written to ``out_y[j, :]`` (state) and
    ``out_aux[j, :] = (τ, s, e1, e2)``. The disturbance step is on at a stage time ``t`` iff
    ``t >= step_time``. After every step the state is checked (finite, ``|y| <= bound``).

    Returns ``(status, t_fail, quantity, n_rhs)``.
    """
    n = N_STATE
    y = np.empty(n)
    yt = np.empty(n)
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    for i in range(n):
        y[i] = y0[i]
    n_rhs = 0
    j = 0
    n_keep = keep.shape[0]
    hdt = 0.5 * dt
    dk = np.int64(DIST_DIRECT)   # runtime: the one _rhs_call of every integrator
    for k in range(n_steps + 1):
        t = t0 + hdt * (2 * k)
        tau, s, e1, e2 = _rhs_call(t, y, k1, plant, refc, refs, gains, dist,
                                   t >= step_time, dk)
        n_rhs += 1
        st, q = _check_state(y, tau, bound)
        if st != STATUS_OK:
            return st, t, q, n_rhs
        if j < n_keep and keep[j] == k:
            for i in range(n):
                out_y[j, i] = y[i]
            out_aux[j, 0] = tau
            out_aux[j, 1] = s
            out_aux[j, 2] = e1
            out_aux[j, 3] = e2
            j += 1
        if k == n_steps:
            break
        th = t0 + hdt * (2 * k + 1)
        for i in range(n):
            yt[i] = y[i] + hdt * k1[i]
        _rhs_call(th, yt, k2, plant, refc, refs, gains, dist, th >= step_time, dk)
        for i in range(n):
            yt[i] = y[i] + hdt * k2[i]
        _rhs_call(th, yt, k3, plant, refc, refs, gains, dist, th >= step_time, dk)
        t1 = t0 + hdt * (2 * k + 2)
        for i in range(n):
            yt[i] = y[i] + dt * k3[i]
        _rhs_call(t1, yt, k4, plant, refc, refs, gains, dist, t1 >= step_time, dk)
        n_rhs += 3
        for i in range(n):
            y[i] = y[i] + (dt / 6.0) * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
    return STATUS_OK, t0 + n_steps * dt, -1, n_rhs


@njit(cache=True)
def _plant_rhs(y, tau, d, plant, out):
    """Plant of eq. 2 only (held torque ``tau`` and disturbance ``d``), as ``"rk4-zoh"``."""
    eta = y[0]
    spring = plant[0] * (y[2] - eta)
    out[0] = y[1]
    out[1] = (spring - plant[3] * math.sin(eta)) / plant[2]
    out[2] = y[3]
    out[3] = (tau + d - spring) / plant[1]


@njit(cache=True)
def rk4_zoh_integrate(plant, refc, refs, gains, dist, step_time, y0, t0, dt, n_steps, keep,
                      bound, out_y, out_aux, hold):
    """Sampled (digital) controller, as the numpy backend ``"rk4-zoh"`` of ``simulate``.

    At each sample time ``t_k = t0 + k·hold·dt`` (``hold`` >= 1 RK4 substeps per sample, a
    runtime int) the law is evaluated once and ``τ`` (and the disturbance ``d(t_k)``) are
    held while RK4 integrates the plant over the ``hold`` substeps; the controller state
    advances by ``dt·ż(t_k)`` per substep. Saved rows between samples carry the held
    ``(τ, s, e1, e2)`` of the last sample. Same arguments and return value as
    :func:`rk4_integrate`, plus ``hold``.
    """
    n = N_STATE
    y = np.empty(n)
    yt = np.empty(n)
    k0 = np.empty(n)
    k1 = np.empty(4)
    k2 = np.empty(4)
    k3 = np.empty(4)
    k4 = np.empty(4)
    for i in range(n):
        y[i] = y0[i]
    n_rhs = 0
    j = 0
    n_keep = keep.shape[0]
    tau = s = e1 = e2 = d = 0.0
    dk = np.int64(DIST_DIRECT)   # runtime: the one _rhs_call of every integrator
    for k in range(n_steps + 1):
        t = t0 + dt * k
        if k % hold == 0:
            tau, s, e1, e2 = _rhs_call(t, y, k0, plant, refc, refs, gains, dist,
                                       t >= step_time, dk)
            d = disturbance_eval(t, dist, t >= step_time)
            n_rhs += 1
        st, q = _check_state(y, tau, bound)
        if st != STATUS_OK:
            return st, t, q, n_rhs
        if j < n_keep and keep[j] == k:
            for i in range(n):
                out_y[j, i] = y[i]
            out_aux[j, 0] = tau
            out_aux[j, 1] = s
            out_aux[j, 2] = e1
            out_aux[j, 3] = e2
            j += 1
        if k == n_steps:
            break
        _plant_rhs(y, tau, d, plant, k1)
        for i in range(4):
            yt[i] = y[i] + 0.5 * dt * k1[i]
        _plant_rhs(yt, tau, d, plant, k2)
        for i in range(4):
            yt[i] = y[i] + 0.5 * dt * k2[i]
        _plant_rhs(yt, tau, d, plant, k3)
        for i in range(4):
            yt[i] = y[i] + dt * k3[i]
        _plant_rhs(yt, tau, d, plant, k4)
        for i in range(4):
            y[i] = y[i] + (dt / 6.0) * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
        y[4] = y[4] + dt * k0[4]
    return STATUS_OK, t0 + n_steps * dt, -1, n_rhs


# ---------------------------------------------------------------------------------------
# adaptive Dormand-Prince 5(4) with dense output
# ---------------------------------------------------------------------------------------
_DP_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0])
_DP_A = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [1 / 5, 0.0, 0.0, 0.0, 0.0],
    [3 / 40, 9 / 40, 0.0, 0.0, 0.0],
    [44 / 45, -56 / 15, 32 / 9, 0.0, 0.0],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0.0],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
])
_DP_B = np.array([35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])
_DP_E = np.array([-71 / 57600, 0.0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40])
# Shampine's quartic dense output (as in scipy's RK45)
_DP_P = np.array([
    [1.0, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
    [0.0, 0.0, 0.0, 0.0],
    [0.0, 131558114200 / 32700410799, -68118460800 / 10900136933,
     87487479700 / 32700410799],
    [0.0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
    [0.0, 127303824393 / 49829197408, -318862633887 / 49829197408,
     701980252875 / 199316789632],
    [0.0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
    [0.0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423],
])
_SAFETY = 0.9
_MIN_FACTOR = 0.2
_MAX_FACTOR = 10.0


@njit(cache=True)
def _rms_scaled(v, y, y_new, rtol, atol):
    acc = 0.0
    for i in range(N_STATE):
        sc = atol + rtol * max(abs(y[i]), abs(y_new[i]))
        r = v[i] / sc
        acc += r * r
    return math.sqrt(acc / N_STATE)


@njit(cache=True)
def _adaptive_start(plant, refc, refs, gains, dist, step_time, y0, t0, t1, t_eval, breaks,
                    bound, y, f, out_y, out_aux, dkind=DIST_DIRECT):
    """Common start of the adaptive solvers (one right-hand-side call).

    Copies ``y0`` into ``y``, evaluates ``f = rhs(t0, y)``, checks the state and stores it
    at the output times ``<= t0``. Returns ``(status, quantity, j, seg_end, step_on)``
    with ``j`` the first output index still to fill.
    """
    for i in range(N_STATE):
        y[i] = y0[i]
    seg_end = breaks[0] if breaks.shape[0] > 0 else t1
    step_on = t0 >= step_time
    tau, s, e1, e2 = _rhs_call(t0, y, f, plant, refc, refs, gains, dist, step_on, dkind)
    st, qi = _check_state(y, tau, bound)
    if st != STATUS_OK:
        return st, qi, 0, seg_end, step_on
    j = 0
    want_aux = out_aux.shape[0] > 0
    while j < t_eval.shape[0] and t_eval[j] <= t0:
        for i in range(N_STATE):
            out_y[j, i] = y[i]
        if want_aux:
            out_aux[j, 0] = tau
            out_aux[j, 1] = s
            out_aux[j, 2] = e1
            out_aux[j, 3] = e2
        j += 1
    return st, qi, j, seg_end, step_on


@njit(cache=True)
def _initial_step(plant, refc, refs, gains, dist, step_on, y, f, t0, seg_end, rtol, atol,
                  h0, max_step, order, yt, scratch, dkind=DIST_DIRECT):
    """First step size (Hairer, Nørsett & Wanner II.4; as scipy's select_initial_step).

    ``h0 > 0`` is taken as given; ``order`` is the error estimator's order (5 for DOPRI5,
    8 for DOP853). ``yt`` and ``scratch`` are work arrays. Returns ``(h_abs, n_rhs)``.
    """
    n = N_STATE
    n_rhs = 0
    if h0 > 0.0:
        h_abs = h0
    else:
        d0 = 0.0
        d1 = 0.0
        for i in range(n):
            sc = atol + abs(y[i]) * rtol
            d0 += (y[i] / sc) ** 2
            d1 += (f[i] / sc) ** 2
        d0 = math.sqrt(d0 / n)
        d1 = math.sqrt(d1 / n)
        if d0 < 1e-5 or d1 < 1e-5:
            ha = 1e-6
        else:
            ha = 0.01 * d0 / d1
        ha = min(ha, seg_end - t0)
        for i in range(n):
            yt[i] = y[i] + ha * f[i]
        _rhs_call(t0 + ha, yt, scratch, plant, refc, refs, gains, dist, step_on, dkind)
        n_rhs += 1
        d2 = 0.0
        for i in range(n):
            sc = atol + abs(y[i]) * rtol
            d2 += ((scratch[i] - f[i]) / sc) ** 2
        d2 = math.sqrt(d2 / n) / ha
        if d1 <= 1e-15 and d2 <= 1e-15:
            hb = max(1e-6, ha * 1e-3)
        else:
            hb = (0.01 / max(d1, d2)) ** (1.0 / order)
        h_abs = min(100.0 * ha, hb)
    return min(h_abs, max_step), n_rhs


@njit(cache=True)
def _next_segment(plant, refc, refs, gains, dist, step_time, t, t1, breaks, seg, y, f,
                  dkind=DIST_DIRECT):
    """Restart at break point ``t``: next segment, disturbance switch, fresh ``f = rhs(t, y)``.

    Returns ``(seg, seg_end, step_on)`` (one right-hand-side call).
    """
    seg += 1
    seg_end = breaks[seg] if seg < breaks.shape[0] else t1
    step_on = t >= step_time
    _rhs_call(t, y, f, plant, refc, refs, gains, dist, step_on, dkind)
    return seg, seg_end, step_on


@njit(cache=True)
def dopri5_integrate(plant, refc, refs, gains, dist, step_time, y0, t0, t1, t_eval, breaks,
                     rtol, atol, h0, max_step, max_steps, bound, out_y, out_aux):
    """Adaptive Dormand-Prince 5(4) from ``t0`` to ``t1`` with output at ``t_eval``.

    Parameters (besides the packed model, see the module docstring)
    ---------------------------------------------------------------
    step_time : float
        Time of the disturbance step [s]; it must be one of ``breaks`` if inside (t0, t1).
    t_eval : float64[n_out]
        Ascending output times in ``[t0, t1]``; dense output (4th order, Shampine) between
        steps, the exact step value on step ends.
    breaks : float64[n_b]
        Ascending times strictly inside ``(t0, t1)`` where the right-hand side is not smooth
        (``t_f``, ``step_time``): the solver steps exactly onto them and restarts (fresh first
        stage, disturbance step switched according to the new segment).
    rtol, atol : float
        Relative and absolute tolerances of the mixed RMS error norm (as scipy).
    h0 : float
        First step [s]; ``<= 0`` selects it automatically (Hairer's heuristic).
    max_step : float
        Largest step [s].
    max_steps : int
        Largest number of attempted steps.
    out_y, out_aux : float64[n_out, 5], float64[n_out, 4] or float64[0, 4]
        Outputs: the state and ``(τ, s, e1, e2)`` at ``t_eval``. An ``out_aux`` with no rows
        skips the law evaluation at the output times (one right-hand side per output time
        otherwise); :func:`aux_eval` computes the same values afterwards, bit for bit.

    Returns ``(status, t_fail, quantity, n_rhs, n_accepted, n_rejected)``.
    """
    n = N_STATE
    y = np.empty(n)
    y_new = np.empty(n)
    yt = np.empty(n)
    f = np.empty(n)
    kk = np.empty((7, n))
    err = np.empty(n)
    q = np.empty((n, 4))
    n_out = t_eval.shape[0]
    want_aux = out_aux.shape[0] > 0     # (0, 4): no aux outputs (aux_eval computes them)
    n_acc = 0
    n_rej = 0
    t = t0
    seg = 0
    st, qi, j, seg_end, step_on = _adaptive_start(plant, refc, refs, gains, dist, step_time,
                                                  y0, t0, t1, t_eval, breaks, bound, y, f,
                                                  out_y, out_aux)
    n_rhs = 1
    if st != STATUS_OK:
        return st, t, qi, n_rhs, n_acc, n_rej
    h_abs, n_init = _initial_step(plant, refc, refs, gains, dist, step_on, y, f, t0, seg_end,
                                  rtol, atol, h0, max_step, 5.0, yt, err)
    n_rhs += n_init
    n_steps = 0
    while t < t1:
        min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
        rejected = False
        while True:
            n_steps += 1
            if n_steps > max_steps:
                return STATUS_MAX_STEPS, t, 6, n_rhs, n_acc, n_rej
            if h_abs < min_step:
                return STATUS_STEP_UNDERFLOW, t, 6, n_rhs, n_acc, n_rej
            t_new = t + h_abs
            if t_new >= seg_end:
                t_new = seg_end
            h = t_new - t
            for i in range(n):
                kk[0, i] = f[i]
            for stg in range(1, 6):
                for i in range(n):
                    acc = 0.0
                    for m in range(stg):
                        acc += _DP_A[stg, m] * kk[m, i]
                    yt[i] = y[i] + h * acc
                ts = t_new if stg == 5 else t + _DP_C[stg] * h
                closed_loop_rhs(ts, yt, kk[stg], plant, refc, refs, gains, dist, step_on)
            for i in range(n):
                acc = 0.0
                for m in range(6):
                    acc += _DP_B[m] * kk[m, i]
                y_new[i] = y[i] + h * acc
            tau, s, e1, e2 = _rhs_call(t_new, y_new, kk[6], plant, refc, refs, gains,
                                             dist, step_on)
            n_rhs += 6
            for i in range(n):
                acc = 0.0
                for m in range(7):
                    acc += _DP_E[m] * kk[m, i]
                err[i] = h * acc
            err_norm = _rms_scaled(err, y, y_new, rtol, atol)
            if not math.isfinite(err_norm):
                err_norm = 1e10  # treat as a failed step: shrink
            if err_norm < 1.0:
                if err_norm == 0.0:
                    factor = _MAX_FACTOR
                else:
                    factor = min(_MAX_FACTOR, _SAFETY * err_norm ** (-0.2))
                if rejected:
                    factor = min(1.0, factor)
                h_abs = min(h_abs * factor, max_step)
                break
            h_abs *= max(_MIN_FACTOR, _SAFETY * err_norm ** (-0.2))
            rejected = True
            n_rej += 1
        n_acc += 1
        st, qi = _check_state(y_new, tau, bound)
        if st != STATUS_OK:
            return st, t_new, qi, n_rhs, n_acc, n_rej
        # dense output for t_eval in (t, t_new]
        if j < n_out and t_eval[j] <= t_new:
            for i in range(n):
                for c4 in range(4):
                    acc = 0.0
                    for m in range(7):
                        acc += kk[m, i] * _DP_P[m, c4]
                    q[i, c4] = acc
            while j < n_out and t_eval[j] <= t_new:
                te = t_eval[j]
                if te == t_new:
                    for i in range(n):
                        out_y[j, i] = y_new[i]
                    if want_aux:
                        out_aux[j, 0] = tau
                        out_aux[j, 1] = s
                        out_aux[j, 2] = e1
                        out_aux[j, 3] = e2
                else:
                    x = (te - t) / h
                    for i in range(n):
                        xp = x
                        acc = 0.0
                        for c4 in range(4):
                            acc += q[i, c4] * xp
                            xp *= x
                        yt[i] = y[i] + h * acc
                        out_y[j, i] = yt[i]
                    if want_aux:
                        ta, sa, e1a, e2a = _rhs_call(te, yt, err, plant, refc, refs, gains,
                                                     dist, step_on)
                        out_aux[j, 0] = ta
                        out_aux[j, 1] = sa
                        out_aux[j, 2] = e1a
                        out_aux[j, 3] = e2a
                j += 1
        t = t_new
        for i in range(n):
            y[i] = y_new[i]
            f[i] = kk[6, i]
        if t >= seg_end and t < t1:
            seg, seg_end, step_on = _next_segment(plant, refc, refs, gains, dist, step_time,
                                                  t, t1, breaks, seg, y, f)
            n_rhs += 1
    return STATUS_OK, t, -1, n_rhs, n_acc, n_rej


from flexjoint._compiled import dop853_tableau as _d853  # noqa: E402

# DOP853 tableau (Hairer's coefficients, vendored from scipy)
_D8_A = np.ascontiguousarray(_d853.A, dtype=float)      # (16, 16), rows 13-15: dense output
_D8_B = np.ascontiguousarray(_d853.B, dtype=float)      # (12,)
_D8_C = np.ascontiguousarray(_d853.C, dtype=float)      # (16,)
_D8_E3 = np.ascontiguousarray(_d853.E3, dtype=float)    # (13,)
_D8_E5 = np.ascontiguousarray(_d853.E5, dtype=float)    # (13,)
_D8_D = np.ascontiguousarray(_d853.D, dtype=float)      # (4, 16)


@njit(cache=True, inline="always")
def _stage_sum(A, stg, kk, y, h, out):
    """Stage argument ``out = y + h Σ_{m<stg} A[stg, m] kk[m]``, summed in increasing ``m``.

    The same operations in the same order as the plain double loop, except that zero
    coefficients are skipped (adding ``0·k`` changes no finite sum): DOP853's tableau is
    ~30 % zeros. The component loop is innermost (contiguous rows of ``kk``).
    """
    n = out.shape[0]
    for i in range(n):
        out[i] = 0.0
    for m in range(stg):
        a = A[stg, m]
        if a != 0.0:
            for i in range(n):
                out[i] += a * kk[m, i]
    for i in range(n):
        out[i] = y[i] + h * out[i]


@njit(cache=True, inline="always")
def dop853_error_norm(kk, y, y_new, h, rtol, atol):
    """DOP853's combined error norm (Hairer's dop853.f, as scipy's ``DOP853``).

    ``|h| ‖e5‖² / √((‖e5‖² + 0.01 ‖e3‖²) n)`` with ``e5 = Σ E5[m] k_m / sc``,
    ``e3 = Σ E3[m] k_m / sc`` and ``sc = atol + rtol max(|y|, |y_new|)`` (13 stages in ``kk``).
    """
    n = y.shape[0]
    e5n = 0.0
    e3n = 0.0
    for i in range(n):
        a5 = 0.0
        a3 = 0.0
        for m in range(13):
            if _D8_E5[m] != 0.0 or _D8_E3[m] != 0.0:   # 5 of 13 are 0 in both
                a5 += _D8_E5[m] * kk[m, i]
                a3 += _D8_E3[m] * kk[m, i]
        sc = atol + rtol * max(abs(y[i]), abs(y_new[i]))
        e5n += (a5 / sc) ** 2
        e3n += (a3 / sc) ** 2
    if e5n == 0.0 and e3n == 0.0:
        return 0.0
    return abs(h) * e5n / math.sqrt((e5n + 0.01 * e3n) * n)


@njit(cache=True, inline="always")
def dop853_rms5_norm(kk, y, y_new, h, rtol, atol):
    """Mixed RMS norm of DOP853's embedded 5th-order error estimate alone.

    ``|h| √(Σ (e5_i / sc_i)² / n)`` with ``e5 = Σ E5[m] k_m`` and ``sc = atol + rtol
    max(|y|, |y_new|)``: the norm of DOPRI5 applied to the 8(5) pair. Unlike Hairer's
    combined estimate (:func:`dop853_error_norm`), which divides by the 3rd-order estimate
    and can under-estimate a step across a zero crossing of the sliding variable (where
    ``sig(s)^{1-α_s}`` is not Lipschitz), it does not rely on the two estimates being
    consistent: on the fixed-time loop it keeps e1 within ~1e-9 rad where the combined
    one gives 1e-7 on some plants (``benchmarks/run.py``, docs/performance.md).
    """
    n = y.shape[0]
    e5n = 0.0
    for i in range(n):
        a5 = 0.0
        for m in range(13):
            if _D8_E5[m] != 0.0:
                a5 += _D8_E5[m] * kk[m, i]
        sc = atol + rtol * max(abs(y[i]), abs(y_new[i]))
        e5n += (a5 / sc) ** 2
    return abs(h) * math.sqrt(e5n / n)


#: ``error_norm`` codes of :func:`dop853_integrate`
DOP853_NORM_HAIRER = 0
DOP853_NORM_RMS5 = 1


@njit(cache=True)
def _dop853_core(kind, plant, refc, refs, gains, dist, step_time, y0, t0, t1, t_eval, breaks,
                 rtol, atol, h0, max_step, max_steps, bound, out_y, out_aux, error_norm,
                 dkind):
    """:func:`dop853_integrate` for the law ``kind`` (a runtime value, ``gains[0]``'s law:
    one specialisation serves both laws; a literal compiled the core twice)."""
    kr = plant[4] / plant[5]
    n = N_STATE
    y = np.empty(n)
    y_new = np.empty(n)
    yt = np.empty(n)
    f = np.empty(n)
    kk = np.empty((16, n))
    err = np.empty(n)
    q = np.empty((7, n))
    n_out = t_eval.shape[0]
    want_aux = out_aux.shape[0] > 0     # (0, 4): no aux outputs (aux_eval computes them)
    n_acc = 0
    n_rej = 0
    t = t0
    seg = np.int64(0)      # a runtime int (a literal 0 typed _next_segment twice)
    st, qi, j, seg_end, step_on = _adaptive_start(plant, refc, refs, gains, dist, step_time,
                                                  y0, t0, t1, t_eval, breaks, bound, y, f,
                                                  out_y, out_aux, dkind)
    n_rhs = 1
    if st != STATUS_OK:
        return st, t, qi, n_rhs, n_acc, n_rej
    h_abs, n_init = _initial_step(plant, refc, refs, gains, dist, step_on, y, f, t0, seg_end,
                                  rtol, atol, h0, max_step, 8.0, yt, err, dkind)
    n_rhs += n_init
    err_old = 1e-4
    n_steps = 0
    while t < t1:
        min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
        rejected = False
        while True:
            n_steps += 1
            if n_steps > max_steps:
                return STATUS_MAX_STEPS, t, 6, n_rhs, n_acc, n_rej
            if h_abs < min_step:
                return STATUS_STEP_UNDERFLOW, t, 6, n_rhs, n_acc, n_rej
            t_new = t + h_abs
            if t_new >= seg_end:
                t_new = seg_end
            h = t_new - t
            for i in range(n):
                kk[0, i] = f[i]
            for stg in range(1, 12):
                _stage_sum(_D8_A, stg, kk, y, h, yt)
                ts = t + _D8_C[stg] * h
                closed_loop_rhs_k(kind, kr, ts, yt, kk[stg], plant, refc, refs, gains, dist,
                                  step_on, dkind)
            for i in range(n):
                acc = 0.0
                for m in range(12):
                    b = _D8_B[m]
                    if b != 0.0:            # 4 of the 12 weights are 0
                        acc += b * kk[m, i]
                y_new[i] = y[i] + h * acc
            tau, s, e1, e2 = _rhs_call(t_new, y_new, kk[12], plant, refc, refs, gains,
                                       dist, step_on, dkind)
            n_rhs += 12
            if error_norm == DOP853_NORM_RMS5:
                err_norm = dop853_rms5_norm(kk, y, y_new, h, rtol, atol)
            else:
                err_norm = dop853_error_norm(kk, y, y_new, h, rtol, atol)
            if not math.isfinite(err_norm):
                err_norm = 1e10  # treat as a failed step: shrink
            if err_norm < 1.0:
                if err_norm == 0.0:
                    factor = _MAX_FACTOR
                else:
                    # PI step control (Hairer's DOP853 with beta = 0.04)
                    factor = min(_MAX_FACTOR, _SAFETY * err_norm ** (-0.117) * err_old**0.04)
                if rejected:
                    factor = min(1.0, factor)
                h_abs = min(h_abs * factor, max_step)
                err_old = max(err_norm, 1e-4)
                break
            h_abs *= max(_MIN_FACTOR, _SAFETY * err_norm ** (-0.125))
            rejected = True
            n_rej += 1
        n_acc += 1
        st, qi = _check_state(y_new, tau, bound)
        if st != STATUS_OK:
            return st, t_new, qi, n_rhs, n_acc, n_rej
        # dense output for t_eval in (t, t_new]
        if j < n_out and t_eval[j] <= t_new:
            # the three extra stages of the 7th-order dense output (as scipy's DOP853)
            for stg in range(13, 16):
                _stage_sum(_D8_A, stg, kk, y, h, yt)
                closed_loop_rhs_k(kind, kr, t + _D8_C[stg] * h, yt, kk[stg], plant, refc,
                                  refs, gains, dist, step_on, dkind)
            n_rhs += 3
            for i in range(n):
                dy_ = y_new[i] - y[i]
                q[0, i] = dy_
                q[1, i] = h * kk[0, i] - dy_
                q[2, i] = 2.0 * dy_ - h * (kk[12, i] + kk[0, i])
                for r4 in range(4):
                    acc = 0.0
                    for m in range(16):
                        acc += _D8_D[r4, m] * kk[m, i]
                    q[3 + r4, i] = h * acc
            while j < n_out and t_eval[j] <= t_new:
                te = t_eval[j]
                if te == t_new:
                    for i in range(n):
                        out_y[j, i] = y_new[i]
                    if want_aux:
                        out_aux[j, 0] = tau
                        out_aux[j, 1] = s
                        out_aux[j, 2] = e1
                        out_aux[j, 3] = e2
                else:
                    x = (te - t) / h
                    for i in range(n):
                        acc = 0.0
                        for r7 in range(6, -1, -1):
                            acc += q[r7, i]
                            if (6 - r7) % 2 == 0:
                                acc *= x
                            else:
                                acc *= 1.0 - x
                        yt[i] = y[i] + acc
                        out_y[j, i] = yt[i]
                    if want_aux:
                        ta, sa, e1a, e2a = _rhs_call(te, yt, err, plant, refc, refs, gains,
                                                     dist, step_on, dkind)
                        out_aux[j, 0] = ta
                        out_aux[j, 1] = sa
                        out_aux[j, 2] = e1a
                        out_aux[j, 3] = e2a
                j += 1
        t = t_new
        for i in range(n):
            y[i] = y_new[i]
            f[i] = kk[12, i]
        if t >= seg_end and t < t1:
            seg, seg_end, step_on = _next_segment(plant, refc, refs, gains, dist, step_time,
                                                  t, t1, breaks, seg, y, f, dkind)
            n_rhs += 1
    return STATUS_OK, t, -1, n_rhs, n_acc, n_rej


@njit(cache=True)
def dop853_integrate(plant, refc, refs, gains, dist, step_time, y0, t0, t1, t_eval, breaks,
                     rtol, atol, h0, max_step, max_steps, bound, out_y, out_aux,
                     error_norm=DOP853_NORM_HAIRER, dkind=DIST_DIRECT):
    """Adaptive Dormand-Prince 8(5,3) (DOP853, Hairer's code as in scipy) with output at ``t_eval``.

    Same arguments (``out_aux`` with no rows: no aux outputs), break-point handling and
    return value as :func:`dopri5_integrate`;
    error norm as scipy's DOP853 (5th- and 3rd-order estimates combined), PI step-size
    control (Hairer's, beta = 0.04: without it the error of this non-smooth loop is not
    monotone in rtol), 7th-order dense output (3 extra stages, only for steps that contain
    output times).

    Parameters (besides the packed model, see the module docstring)
    ---------------------------------------------------------------
    step_time, t_eval, breaks, rtol, atol, h0, max_step, max_steps
        As :func:`dopri5_integrate` (output by the 7th-order dense output here).
    error_norm : int
        ``DOP853_NORM_HAIRER`` (0, default): Hairer's combined 5th/3rd-order estimate, as
        scipy's DOP853; ``DOP853_NORM_RMS5`` (1): :func:`dop853_rms5_norm` (what
        ``simulate(solver="auto")`` uses for the fixed-time law).
    dkind : int
        Format of ``dist``: ``DIST_DIRECT`` (0, default; :func:`disturbance_eval`) or
        ``DIST_COMB`` (1; :func:`comb_disturbance`, the studies' rows): the study kernel
        :func:`flexjoint._compiled.study_kernels.study_dop853` runs this very integrator.

    Returns ``(status, t_fail, quantity, n_rhs, n_accepted, n_rejected)``.
    """
    # every caller passes error_norm and dkind as runtime int64 (the Python backend, the
    # batches, study_kernels.study_dop853): one specialisation of the core serves them all
    kind = KIND_FIXED_TIME if gains[0] == 0.0 else KIND_FINITE_TIME
    return _dop853_core(kind, plant, refc, refs, gains, dist, step_time, y0, t0, t1, t_eval,
                        breaks, rtol, atol, h0, max_step, max_steps, bound, out_y, out_aux,
                        error_norm, dkind)


@njit(cache=True)
def aux_eval(t_eval, ys, plant, refc, refs, gains, dist, out_aux):
    """``out_aux[j] = (τ, s, e1, e2)`` of the closed loop at ``(t_eval[j], ys[j])``.

    The law of :func:`closed_loop_rhs` (the same compiled code as the integrators' output
    evaluation, so the values are bit for bit those an integrator writes to a full
    ``out_aux``): the adaptive solvers skip that evaluation when given an empty
    ``out_aux`` and the driver calls this on first access of ``u``/``tau``/``s``. The
    disturbance does not enter ``(τ, s, e1, e2)``. Rows with a non-finite state give NaN.
    """
    dy = np.empty(N_STATE)
    y = np.empty(N_STATE)
    for j in range(t_eval.shape[0]):
        ok = True
        for i in range(N_STATE):
            y[i] = ys[j, i]
            if not math.isfinite(y[i]):
                ok = False
        if not ok:
            for c in range(4):
                out_aux[j, c] = np.nan
            continue
        tau, s, e1, e2 = closed_loop_rhs(t_eval[j], y, dy, plant, refc, refs, gains, dist,
                                         False)
        out_aux[j, 0] = tau
        out_aux[j, 1] = s
        out_aux[j, 2] = e1
        out_aux[j, 3] = e2


# ---------------------------------------------------------------------------------------
# batch drivers (one scalar run per prange iteration: identical to the run done alone)
# ---------------------------------------------------------------------------------------
@njit(cache=True, parallel=True)
def rk4_batch(plants, refcs, refss, gainss, dists, step_times, y0s, t0, dt, n_steps, keep,
              bound, out_y, out_aux, status, t_fail, quantity, n_rhs):
    """Run :func:`rk4_integrate` for every row of the per-run arrays (parallel)."""
    for r in prange(plants.shape[0]):
        st, tf_, qq, nr = rk4_integrate(plants[r], refcs[r], refss[r], gainss[r], dists[r],
                                        step_times[r], y0s[r], t0, dt, n_steps, keep, bound,
                                        out_y[r], out_aux[r])
        status[r] = st
        t_fail[r] = tf_
        quantity[r] = qq
        n_rhs[r] = nr


@njit(cache=True, parallel=True)
def rk4_zoh_batch(plants, refcs, refss, gainss, dists, step_times, y0s, t0, dt, n_steps, keep,
                  bound, out_y, out_aux, status, t_fail, quantity, n_rhs, hold):
    """Run :func:`rk4_zoh_integrate` for every row of the per-run arrays (parallel)."""
    for r in prange(plants.shape[0]):
        st, tf_, qq, nr = rk4_zoh_integrate(plants[r], refcs[r], refss[r], gainss[r],
                                            dists[r], step_times[r], y0s[r], t0, dt, n_steps,
                                            keep, bound, out_y[r], out_aux[r], hold)
        status[r] = st
        t_fail[r] = tf_
        quantity[r] = qq
        n_rhs[r] = nr


@njit(cache=True, parallel=True)
def dopri5_batch(plants, refcs, refss, gainss, dists, step_times, y0s, t0, t1, t_eval, breakss,
                 n_breaks, rtol, atol, h0, max_step, max_steps, bound, out_y, out_aux, status,
                 t_fail, quantity, n_rhs):
    """Run :func:`dopri5_integrate` for every row of the per-run arrays (parallel).

    ``breakss[r, :n_breaks[r]]`` are the break points of run ``r``.
    """
    for r in prange(plants.shape[0]):
        st, tf_, qq, nr, na, nj = dopri5_integrate(
            plants[r], refcs[r], refss[r], gainss[r], dists[r], step_times[r], y0s[r], t0, t1,
            t_eval, breakss[r, : n_breaks[r]], rtol, atol, h0, max_step, max_steps, bound,
            out_y[r], out_aux[r])
        status[r] = st
        t_fail[r] = tf_
        quantity[r] = qq
        n_rhs[r] = nr


@njit(cache=True, parallel=True)
def dop853_batch(plants, refcs, refss, gainss, dists, step_times, y0s, t0, t1, t_eval, breakss,
                 n_breaks, rtol, atol, h0, max_step, max_steps, bound, out_y, out_aux, status,
                 t_fail, quantity, n_rhs):
    """Run :func:`dop853_integrate` for every row of the per-run arrays (parallel)."""
    for r in prange(plants.shape[0]):
        st, tf_, qq, nr, na, nj = dop853_integrate(
            plants[r], refcs[r], refss[r], gainss[r], dists[r], step_times[r], y0s[r], t0, t1,
            t_eval, breakss[r, : n_breaks[r]], rtol, atol, h0, max_step, max_steps, bound,
            out_y[r], out_aux[r], np.int64(DOP853_NORM_HAIRER), np.int64(DIST_DIRECT))
        status[r] = st
        t_fail[r] = tf_
        quantity[r] = qq
        n_rhs[r] = nr


@njit(cache=True, parallel=True)
def dop853_rms5_batch(plants, refcs, refss, gainss, dists, step_times, y0s, t0, t1, t_eval,
                      breakss, n_breaks, rtol, atol, h0, max_step, max_steps, bound, out_y,
                      out_aux, status, t_fail, quantity, n_rhs):
    """:func:`dop853_batch` with the ``DOP853_NORM_RMS5`` error norm (parallel)."""
    for r in prange(plants.shape[0]):
        st, tf_, qq, nr, na, nj = dop853_integrate(
            plants[r], refcs[r], refss[r], gainss[r], dists[r], step_times[r], y0s[r], t0, t1,
            t_eval, breakss[r, : n_breaks[r]], rtol, atol, h0, max_step, max_steps, bound,
            out_y[r], out_aux[r], np.int64(DOP853_NORM_RMS5), np.int64(DIST_DIRECT))
        status[r] = st
        t_fail[r] = tf_
        quantity[r] = qq
        n_rhs[r] = nr


def max_threads() -> int:
    """Number of threads numba may use (``NUMBA_NUM_THREADS``)."""
    return int(numba.config.NUMBA_NUM_THREADS)
