"""Compiled (numba) closed loop of elastic-joint arms: planar2 (closed form) and URDF chains.

Two plants share the integrators (``kind``): ``0`` the planar two-link arm below, ``1`` any
serial URDF arm through :mod:`flexjoint._compiled.chain` (:func:`chain_rhs`: state ``5n``,
``plant``/``model`` = ``(K, B, D, D_l, F_m, limit)``, motor-reference derivatives by 5-point
stencils in time). Entry point: :func:`run_arm`.

Plant: :class:`flexjoint.models.arm.ElasticJointArm` over
:class:`flexjoint.models.links.Planar2Links` (same closed-form ``M, c, g``), with joint
damping, link damping, motor friction and torque saturation. Controller: the fixed-time
NTSMC (eqs. 49-54) or the finite-time NTSMC (eqs. 59-60) *per joint* on the motor side
(``e1 = θ_ref − θ``, ``e2 = θ̇_ref − θ̇``, ``φ = θ̈_ref + B̂⁻¹[K̂(θ − q) + D̂(θ̇ − q̇) + F̂_m θ̇]``,
``τ = −B̂ u``), using the scalar laws of :mod:`flexjoint._compiled.closed_loop` with
per-joint gains. Reference: per-joint rest-to-rest polynomial link plans ``q_d`` and the
motor reference ``θ_ref`` read as ``none`` (``q_d``), ``static`` (eq. 18,
``q_d + K̂⁻¹ g(q_d)``) or ``exact`` (flatness, ``q_d + K̂⁻¹(M q̈_d + c + g + D̂_l q̇_d)``, needs
the 4th derivative of the plan), computed in closed form by 3-term Taylor jets.

State ``y`` (10) = ``(q1, q2, q̇1, q̇2, θ1, θ2, θ̇1, θ̇2, z1, z2)``; ``z`` is the integral
state of the finite-time law (derivative 0 for the fixed-time law).

Packed arguments (see :func:`pack_planar2`)
--------------------------------------------
plant, model : float64[17]
    ``(a1, a2, h, b1, b2, K1, K2, B1, B2, D1, D2, Dl1, Dl2, Fm1, Fm2, lim1, lim2)``: the
    true plant and the controller's model (links constants of
    :attr:`Planar2Links.constants`, then per-joint parameters; ``lim = inf``: no limit).
refc : float64[2, 5, m]
    Per joint, ascending coefficients in ``τ = t/t_f`` of ``p, p', p'', p''', p''''``.
refs : float64[2, 4]
    Per joint ``(t_f, start, end, Δ)``; the plan is held outside ``[0, t_f]``.
mode : int
    0 ``none``, 1 ``static``, 2 ``exact``.
gains : float64[2, 9]
    Per joint, as ``closed_loop``: ``(0, α, ξ, a, b, c, α_s, k_s, ln ξ)`` (fixed-time) or
    ``(1, q1, q2, α1, α2, κ1, κ2, ω, 0)`` (finite-time), ``(2, k_p, k_d, g_j, B̂_j, 0...)``
    (PD + gravity at the goal, Tomei 1991: ``u = −(g_j + k_p e1 + k_d e2)/B̂_j``),
    ``(3, k_p, k_d, ff, 0...)`` (motor PD + feed-forward,
    :class:`~flexjoint.control.pd_feedforward.MotorPDFeedforward`: ``τ = k_p e1 + k_d e2 +
    ff·(B̂ θ̈_ref + K̂(θ_ref − q_d) + F̂_m θ̇_ref)``, ``u = −τ/B̂``; ``ff`` 0 or 1).

Outputs: ``out_y (m, 10)`` and ``out_aux (m, 8)`` = ``(τ1, τ2, s1, s2, e1_1, e1_2, e2_1, e2_2)``
(``τ`` before saturation; compare with the limits to see clipping).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from flexjoint._compiled.chain import chain_forward, chain_rnea
from flexjoint._compiled.closed_loop import (
    _D8_A,
    _D8_B,
    _D8_C,
    _D8_D,
    _D8_E3,
    _D8_E5,
    _MAX_FACTOR,
    _MIN_FACTOR,
    _SAFETY,
    STATUS_MAX_STEPS,
    STATUS_NONFINITE,
    STATUS_OK,
    STATUS_OUT_OF_BOUND,
    STATUS_STEP_UNDERFLOW,
    _stage_sum,
    finite_time_law,
    fixed_time_law,
)

__all__ = ["N_ARM_STATE", "N_ARM_AUX", "arm_rhs", "chain_rhs", "arm_rk4", "arm_dop853",
           "pack_planar2", "pack_plan", "pack_gains", "pack_joint_parameters", "run_arm",
           "run_planar2", "MODE_CODES", "compiled_trajectory", "pack_tabulated_plan",
           "pack_model_chain",
           "TABULATE_STEP"]

N_ARM_STATE = 10
N_ARM_AUX = 8
MODE_CODES = {"none": 0, "static": 1, "exact": 2}


def pack_planar2(arm) -> np.ndarray:
    """Pack an :class:`~flexjoint.models.arm.ElasticJointArm` over ``Planar2Links``."""
    from flexjoint.errors import InvalidParameterError
    from flexjoint.models.links import Planar2Links

    if not isinstance(arm.links, Planar2Links):
        raise InvalidParameterError(
            f"the compiled arm kernel supports Planar2Links only, got "
            f"{type(arm.links).__name__}")
    return np.concatenate([arm.links.packed(), arm.K, arm.B, arm.D, arm.D_l, arm.F_m,
                           arm.torque_limit]).astype(float)


@njit(cache=True, inline="always")
def _horner(c, j, row, x):
    acc = 0.0
    for k in range(c.shape[2] - 1, -1, -1):
        acc = acc * x + c[j, row, k]
    return acc


@njit(cache=True, inline="always")
def _plan(t, refc, refs, j, out):
    """Plan of joint ``j``: ``out[0..4] = q_d, q̇_d, q̈_d, q⃛_d, q⁗_d`` at ``t``.

    A shaped joint (``refs[j, 4] = p > 0``, :func:`pack_plan`) is ``Σ_i A_i r(t − t_i)`` with
    ``(t_i, A_i) = refs[j, 5 + 2i], refs[j, 6 + 2i]`` (``Σ A_i = 1``). A tabulated joint
    (``refs[j, 4] = −S < 0``, :func:`pack_tabulated_plan`) is a C² piecewise quintic on ``S``
    segments of length ``h = refs[j, 5]`` from ``t = 0``, segment ``s``'s coefficients in
    ``x = t/h − s`` at ``refc[j, 0, 6s:6s + 6]``; held at ``refs[j, 1]`` / ``refs[j, 2]``
    outside ``[0, S h]``.
    """
    if refs.shape[1] > 4 and refs[j, 4] < 0.0:
        nseg = int(-refs[j, 4])
        h = refs[j, 5]
        if t <= 0.0 or t >= nseg * h:
            out[0] = refs[j, 1] if t <= 0.0 else refs[j, 2]
            for k in range(1, 5):
                out[k] = 0.0
            return
        sg = int(t / h)
        if sg >= nseg:
            sg = nseg - 1
        x = t / h - sg
        base = 6 * sg
        sc = 1.0
        for k in range(5):
            acc = 0.0
            for i in range(5, k - 1, -1):
                f = 1.0
                for r in range(k):
                    f *= i - r
                acc = acc * x + f * refc[j, 0, base + i]
            out[k] = acc * sc
            sc = sc / h
        return
    if refs.shape[1] > 4 and refs[j, 4] > 0.0:
        p = int(refs[j, 4])
        acc0 = 0.0
        acc1 = 0.0
        acc2 = 0.0
        acc3 = 0.0
        acc4 = 0.0
        for i in range(p):
            a = refs[j, 6 + 2 * i]
            _plan_base(t - refs[j, 5 + 2 * i], refc, refs, j, out)
            acc0 += a * out[0]
            acc1 += a * out[1]
            acc2 += a * out[2]
            acc3 += a * out[3]
            acc4 += a * out[4]
        out[0] = acc0
        out[1] = acc1
        out[2] = acc2
        out[3] = acc3
        out[4] = acc4
        return
    _plan_base(t, refc, refs, j, out)


@njit(cache=True, inline="always")
def _plan_base(t, refc, refs, j, out):
    """The polynomial (unshaped) plan of joint ``j`` (see :func:`_plan`)."""
    t_f = refs[j, 0]
    if t <= 0.0 or t >= t_f:
        out[0] = refs[j, 1] if t <= 0.0 else refs[j, 2]
        for k in range(1, 5):
            out[k] = 0.0
        return
    tau = t / t_f
    amp = refs[j, 3]
    out[0] = refs[j, 1] + amp * _horner(refc, j, 0, tau)
    sc = amp
    for k in range(1, 5):
        sc = sc / t_f
        out[k] = sc * _horner(refc, j, k, tau)


@njit(cache=True, inline="always")
def _jmul(a0, a1, a2, b0, b1, b2):
    return a0 * b0, a0 * b1 + a1 * b0, a0 * b2 + a1 * b1 + a2 * b0


@njit(cache=True, inline="always")
def _jsincos(x0, x1, x2):
    s0 = math.sin(x0)
    c0 = math.cos(x0)
    s1 = x1 * c0
    c1 = -x1 * s0
    s2 = 0.5 * (x1 * c1 + 2.0 * x2 * c0)
    c2 = -0.5 * (x1 * s1 + 2.0 * x2 * s0)
    return s0, s1, s2, c0, c1, c2


@njit(cache=True, inline="always")
def _motor_reference(t, refc, refs, mode, model, work):
    """``work[10 + 3j + k]`` = ``θ_ref, θ̇_ref, θ̈_ref`` (k = 0, 1, 2) of joint j.

    ``work`` (16) also holds the two plans (``work[0:5]``, ``work[5:10]``): no allocation.
    """
    p1 = work[0:5]
    p2 = work[5:10]
    _plan(t, refc, refs, 0, p1)
    _plan(t, refc, refs, 1, p2)
    for k in range(3):
        work[10 + k] = p1[k]
        work[13 + k] = p2[k]
    if mode == 0:
        return
    a1c, a2c, h, b1, b2 = model[0], model[1], model[2], model[3], model[4]
    K1, K2 = model[5], model[6]
    # jets (normalised Taylor coefficients, 3 terms) of q1, q2, q1 + q2
    _, _, _, c10, c11, c12 = _jsincos(p1[0], p1[1], 0.5 * p1[2])
    _, _, _, d0, d1, d2 = _jsincos(p1[0] + p2[0], p1[1] + p2[1], 0.5 * (p1[2] + p2[2]))
    g1_0 = b1 * c10 + b2 * d0
    g1_1 = b1 * c11 + b2 * d1
    g1_2 = b1 * c12 + b2 * d2
    g2_0 = b2 * d0
    g2_1 = b2 * d1
    g2_2 = b2 * d2
    if mode == 1:
        t1_0, t1_1, t1_2 = g1_0, g1_1, g1_2
        t2_0, t2_1, t2_2 = g2_0, g2_1, g2_2
    else:
        s0, s1, s2, cc0, cc1, cc2 = _jsincos(p2[0], p2[1], 0.5 * p2[2])
        # M11 = a1 + 2h cos q2, M12 = a2 + h cos q2, M22 = a2
        m11_0, m11_1, m11_2 = a1c + 2.0 * h * cc0, 2.0 * h * cc1, 2.0 * h * cc2
        m12_0, m12_1, m12_2 = a2c + h * cc0, h * cc1, h * cc2
        # jets of v = q̇ and a = q̈
        v1_0, v1_1, v1_2 = p1[1], p1[2], 0.5 * p1[3]
        v2_0, v2_1, v2_2 = p2[1], p2[2], 0.5 * p2[3]
        a1_0, a1_1, a1_2 = p1[2], p1[3], 0.5 * p1[4]
        a2_0, a2_1, a2_2 = p2[2], p2[3], 0.5 * p2[4]
        x0, x1, x2 = _jmul(m11_0, m11_1, m11_2, a1_0, a1_1, a1_2)
        y0, y1, y2 = _jmul(m12_0, m12_1, m12_2, a2_0, a2_1, a2_2)
        w0, w1, w2 = _jmul(v1_0, v1_1, v1_2, v2_0, v2_1, v2_2)
        u0, u1, u2 = _jmul(v2_0, v2_1, v2_2, v2_0, v2_1, v2_2)
        hs0, hs1, hs2 = h * s0, h * s1, h * s2
        c_0, c_1, c_2 = _jmul(hs0, hs1, hs2, 2.0 * w0 + u0, 2.0 * w1 + u1, 2.0 * w2 + u2)
        t1_0 = x0 + y0 - c_0 + g1_0
        t1_1 = x1 + y1 - c_1 + g1_1
        t1_2 = x2 + y2 - c_2 + g1_2
        x0, x1, x2 = _jmul(m12_0, m12_1, m12_2, a1_0, a1_1, a1_2)
        w0, w1, w2 = _jmul(v1_0, v1_1, v1_2, v1_0, v1_1, v1_2)
        c_0, c_1, c_2 = _jmul(hs0, hs1, hs2, w0, w1, w2)
        t2_0 = x0 + a2c * a2_0 + c_0 + g2_0
        t2_1 = x1 + a2c * a2_1 + c_1 + g2_1
        t2_2 = x2 + a2c * a2_2 + c_2 + g2_2
        dl1, dl2 = model[11], model[12]
        t1_0 += dl1 * v1_0
        t1_1 += dl1 * v1_1
        t1_2 += dl1 * v1_2
        t2_0 += dl2 * v2_0
        t2_1 += dl2 * v2_1
        t2_2 += dl2 * v2_2
    work[10] += t1_0 / K1
    work[11] += t1_1 / K1
    work[12] += 2.0 * t1_2 / K1
    work[13] += t2_0 / K2
    work[14] += t2_1 / K2
    work[15] += 2.0 * t2_2 / K2


@njit(cache=True, inline="always")
def _joint_law(gains, j, e1, e2, z, phi):
    """``(u, s, ż)`` of joint ``j``: fixed-time (kind 0), finite-time (1) or PD + gravity (2)."""
    if gains[j, 0] == 0.0:
        u, s = fixed_time_law(e1, e2, phi, gains[j, 1], gains[j, 2], gains[j, 3], gains[j, 4],
                              gains[j, 5], gains[j, 6], gains[j, 7], gains[j, 8])
        return u, s, 0.0
    if gains[j, 0] == 1.0:
        return finite_time_law(e1, e2, z, phi, gains[j, 1], gains[j, 2], gains[j, 3],
                               gains[j, 4], gains[j, 5], gains[j, 6], gains[j, 7])
    # PD + gravity at the goal (Tomei 1991): τ = g_j + k_p e1 + k_d e2, u = −τ/B̂_j
    return -(gains[j, 3] + gains[j, 1] * e1 + gains[j, 2] * e2) / gains[j, 4], 0.0, 0.0


@njit(cache=True)
def arm_rhs(t, y, dy, plant, model, refc, refs, mode, gains, aux, work, held, zoh):
    """Closed-loop right-hand side; writes ``dy`` (10) and ``aux`` (8); ``work``: float64[16].

    ``zoh`` (a runtime int): 0 the law at ``(t, y)``; 1 the held sample of a digital
    controller, ``held`` = (τ_0..τ_{n-1}, ż_0..ż_{n-1}) (``aux`` then holds the held τ)."""
    _motor_reference(t, refc, refs, mode, model, work)
    tau0 = 0.0
    tau1 = 0.0
    for j in range(2):
        th = y[4 + j]
        thd = y[6 + j]
        e1 = work[10 + 3 * j] - th
        e2 = work[11 + 3 * j] - thd
        drift = (model[5 + j] * (th - y[j]) + model[9 + j] * (thd - y[2 + j])
                 + model[13 + j] * thd) / model[7 + j]
        phi = work[12 + 3 * j] + drift
        if gains[j, 0] == 3.0:
            # motor PD + the reference's feed-forward B̂θ̈_d + K̂(θ_d − q_d) + F̂_m θ̇_d
            tq = gains[j, 1] * e1 + gains[j, 2] * e2
            if gains[j, 3] != 0.0:
                tq += (model[7 + j] * work[12 + 3 * j]
                       + model[5 + j] * (work[10 + 3 * j] - work[5 * j])
                       + model[13 + j] * work[11 + 3 * j])
            u, s, zd = -tq / model[7 + j], 0.0, 0.0
        else:
            u, s, zd = _joint_law(gains, j, e1, e2, y[8 + j], phi)
        tau = -model[7 + j] * u
        if zoh != 0:
            tau = held[j]
            zd = held[2 + j]
        dy[8 + j] = zd
        aux[j] = tau
        aux[2 + j] = s
        aux[4 + j] = e1
        aux[6 + j] = e2
        if j == 0:
            tau0 = tau
        else:
            tau1 = tau
    # plant
    lim0 = plant[15]
    lim1 = plant[16]
    if tau0 > lim0:
        tau0 = lim0
    elif tau0 < -lim0:
        tau0 = -lim0
    if tau1 > lim1:
        tau1 = lim1
    elif tau1 < -lim1:
        tau1 = -lim1
    q1, q2, v1, v2 = y[0], y[1], y[2], y[3]
    sp1 = plant[5] * (y[4] - q1) + plant[9] * (y[6] - v1)
    sp2 = plant[6] * (y[5] - q2) + plant[10] * (y[7] - v2)
    a1c, a2c, h, b1, b2 = plant[0], plant[1], plant[2], plant[3], plant[4]
    c2 = math.cos(q2)
    hs = h * math.sin(q2)
    c12 = math.cos(q1 + q2)
    m11 = a1c + 2.0 * h * c2
    m12 = a2c + h * c2
    m22 = a2c
    r1 = sp1 - plant[11] * v1 + hs * (2.0 * v1 * v2 + v2 * v2) - b1 * math.cos(q1) - b2 * c12
    r2 = sp2 - plant[12] * v2 - hs * v1 * v1 - b2 * c12
    det = m11 * m22 - m12 * m12
    dy[0] = v1
    dy[1] = v2
    dy[2] = (m22 * r1 - m12 * r2) / det
    dy[3] = (m11 * r2 - m12 * r1) / det
    dy[4] = y[6]
    dy[5] = y[7]
    dy[6] = (tau0 - sp1 - plant[13] * y[6]) / plant[7]
    dy[7] = (tau1 - sp2 - plant[14] * y[7]) / plant[8]

#: finite-difference step in time of the URDF motor reference (see :func:`chain_rhs`) [s]
CHAIN_FD_STEP = 2e-3


@njit(cache=True)
def _chain_reference(t, refc, refs, mode, model, chain, n, ref):
    """``ref[j, 0..2] = θ_ref, θ̇_ref, θ̈_ref`` of a URDF chain.

    ``θ_ref = q_d + K̂⁻¹ f(t)`` with ``f = g(q_d)`` (static) or ``rnea(q_d, q̇_d, q̈_d) + D̂_l q̇_d``
    (exact); ``ḟ`` and ``f̈`` by the 5-point central stencils in time (step
    ``CHAIN_FD_STEP``, truncation O(h⁴), rounding ~ε|f|/h²).
    """
    p = np.empty(5)
    qd = np.empty((5, n))
    vd = np.empty((5, n))
    ad = np.empty((5, n))
    for j in range(n):
        _plan(t, refc, refs, j, p)
        ref[j, 0] = p[0]
        ref[j, 1] = p[1]
        ref[j, 2] = p[2]
    if mode == 0:
        return
    h = CHAIN_FD_STEP
    fk = np.empty((5, n))
    zero = np.zeros(n)
    for kk in range(5):
        tk = t + (kk - 2) * h
        for j in range(n):
            _plan(tk, refc, refs, j, p)
            qd[kk, j] = p[0]
            vd[kk, j] = p[1]
            ad[kk, j] = p[2]
        if mode == 1:
            chain_rnea(chain, qd[kk], zero, zero, True, fk[kk])
        else:
            chain_rnea(chain, qd[kk], vd[kk], ad[kk], True, fk[kk])
            for j in range(n):
                fk[kk, j] += model[3 * n + j] * vd[kk, j]
    for j in range(n):
        f0 = fk[2, j]
        f1 = (fk[0, j] - 8.0 * fk[1, j] + 8.0 * fk[3, j] - fk[4, j]) / (12.0 * h)
        f2 = (-fk[0, j] + 16.0 * fk[1, j] - 30.0 * f0 + 16.0 * fk[3, j] - fk[4, j]) / (
            12.0 * h * h)
        K = model[j]
        ref[j, 0] += f0 / K
        ref[j, 1] += f1 / K
        ref[j, 2] += f2 / K


@njit(cache=True)
def chain_rhs(t, y, dy, plant, model, chain, refc, refs, mode, gains, aux, held, zoh):
    """Closed loop of an n-joint URDF arm: ``y`` (5n) = (q, q̇, θ, θ̇, z), ``aux`` (4n) =
    (τ, s, e1, e2); ``plant``/``model`` (6n) = (K, B, D, D_l, F_m, limit); ``model`` may
    carry a 6n+1-th entry, the offset in ``chain`` of the model's own packed chain
    (:func:`pack_model_chain`)."""
    n = int(chain[0])
    ref = np.empty((n, 3))
    # the model's links (its reference) may differ from the plant's (a payload-scaled plant):
    # then ``model[6n]`` is the offset of the model's packed chain inside ``chain``
    off = int(model[6 * n]) if model.shape[0] > 6 * n else 0
    # the held sample of a digital controller (zoh != 0) needs neither the reference (five
    # RNEA calls for its time derivatives) nor the law: only the plant is evaluated, and
    # aux keeps the sample's s, e1, e2 (what the controller computed at that instant)
    if zoh == 0:
        _chain_reference(t, refc, refs, mode, model, chain[off:], n, ref)
    tau = np.empty(n)
    spring = np.empty(n)
    pj = np.empty(5)
    for j in range(n):
        if zoh != 0:
            tq = held[j]
            zd = held[n + j]
        else:
            th = y[2 * n + j]
            thd = y[3 * n + j]
            e1 = ref[j, 0] - th
            e2 = ref[j, 1] - thd
            drift = (model[j] * (th - y[j]) + model[2 * n + j] * (thd - y[n + j])
                     + model[4 * n + j] * thd) / model[n + j]
            phi = ref[j, 2] + drift
            if gains[j, 0] == 3.0:
                # motor PD + the reference's feed-forward B̂θ̈_d + K̂(θ_d − q_d) + F̂_m θ̇_d
                tq = gains[j, 1] * e1 + gains[j, 2] * e2
                if gains[j, 3] != 0.0:
                    _plan(t, refc, refs, j, pj)
                    tq += (model[n + j] * ref[j, 2] + model[j] * (ref[j, 0] - pj[0])
                           + model[4 * n + j] * ref[j, 1])
                u, s, zd = -tq / model[n + j], 0.0, 0.0
            else:
                u, s, zd = _joint_law(gains, j, e1, e2, y[4 * n + j], phi)
            tq = -model[n + j] * u
            aux[n + j] = s
            aux[2 * n + j] = e1
            aux[3 * n + j] = e2
        dy[4 * n + j] = zd
        aux[j] = tq
        lim = plant[5 * n + j]
        if tq > lim:
            tq = lim
        elif tq < -lim:
            tq = -lim
        tau[j] = tq
        spring[j] = plant[j] * (y[2 * n + j] - y[j]) + plant[2 * n + j] * (
            y[3 * n + j] - y[n + j])
    tl = np.empty(n)
    for j in range(n):
        tl[j] = spring[j] - plant[3 * n + j] * y[n + j]
    qdd = np.empty(n)
    chain_forward(chain, y[0:n], y[n:2 * n], tl, qdd)
    for j in range(n):
        dy[j] = y[n + j]
        dy[n + j] = qdd[j]
        dy[2 * n + j] = y[3 * n + j]
        dy[3 * n + j] = (tau[j] - spring[j] - plant[4 * n + j] * y[3 * n + j]) / plant[n + j]


@njit(cache=True, inline="always")
def _rhs(kind, t, y, dy, plant, model, chain, refc, refs, mode, gains, aux, work, held, zoh):
    if kind == 0:
        arm_rhs(t, y, dy, plant, model, refc, refs, mode, gains, aux, work, held, zoh)
    else:
        chain_rhs(t, y, dy, plant, model, chain, refc, refs, mode, gains, aux, held, zoh)


@njit(cache=True)
def _check(y, aux, bound):
    ny = y.shape[0]
    for i in range(ny):
        if not math.isfinite(y[i]):
            return STATUS_NONFINITE, i
        if abs(y[i]) > bound:
            return STATUS_OUT_OF_BOUND, i
    for i in range(ny // 5):
        if not math.isfinite(aux[i]):
            return STATUS_NONFINITE, ny + i
    return STATUS_OK, -1


@njit(cache=True)
def arm_rk4(kind, plant, model, chain, refc, refs, mode, gains, y0, t0, dt, n_steps, keep,
            bound, out_y, out_aux, hold):
    """Classical RK4 with step ``dt``; grid points ``keep`` (ascending) are written out.

    ``hold`` (a runtime int): 0, the continuous loop (the law at every stage); ``m >= 1``, a
    digital controller of sample time ``m·dt``: the law is evaluated at the samples (steps
    0, m, 2m, ...) from the state there, its torque (and ż) held (zero-order hold) while RK4
    integrates the plant over the ``m`` substeps. Returns ``(status, t_fail, quantity,
    n_rhs)``.
    """
    n = y0.shape[0]
    nj = n // 5
    y = y0.copy()
    yt = np.empty(n)
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    aux = np.empty(out_aux.shape[1])
    scratch = np.empty(out_aux.shape[1])
    work = np.empty(16)
    held = np.zeros(2 * nj)
    j = 0
    n_rhs = 0
    for k in range(n_steps + 1):
        t = t0 + k * dt
        zoh = 0
        if hold > 0:
            if k % hold == 0:           # a sample: the law from the state at t_k
                # zoh a runtime 0 (a literal 0 compiled arm_rhs and chain_rhs twice)
                _rhs(kind, t, y, k1, plant, model, chain, refc, refs, mode, gains, aux, work,
                     held, np.int64(0))
                for i in range(nj):
                    held[i] = aux[i]
                    held[nj + i] = k1[4 * nj + i]
            zoh = 1
        _rhs(kind, t, y, k1, plant, model, chain, refc, refs, mode, gains, aux, work, held,
             zoh)
        n_rhs += 1
        st, qi = _check(y, aux, bound)
        if st != STATUS_OK:
            return st, t, qi, n_rhs
        if j < keep.shape[0] and keep[j] == k:
            out_y[j, :] = y
            out_aux[j, :] = aux
            j += 1
        if k == n_steps:
            break
        th = t + 0.5 * dt
        for i in range(n):
            yt[i] = y[i] + 0.5 * dt * k1[i]
        _rhs(kind, th, yt, k2, plant, model, chain, refc, refs, mode, gains, scratch, work,
             held, zoh)
        for i in range(n):
            yt[i] = y[i] + 0.5 * dt * k2[i]
        _rhs(kind, th, yt, k3, plant, model, chain, refc, refs, mode, gains, scratch, work,
             held, zoh)
        for i in range(n):
            yt[i] = y[i] + dt * k3[i]
        _rhs(kind, t + dt, yt, k4, plant, model, chain, refc, refs, mode, gains, scratch, work,
             held, zoh)
        n_rhs += 3
        for i in range(n):
            y[i] += dt / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
    return STATUS_OK, t0 + n_steps * dt, -1, n_rhs


@njit(cache=True)
def arm_dop853(kind, plant, model, chain, refc, refs, mode, gains, y0, t0, t1, t_eval, breaks,
               rtol, atol, max_step, max_steps, bound, out_y, out_aux):
    """Adaptive DOP853 (as :func:`flexjoint._compiled.closed_loop.dop853_integrate`) on the arm.

    Steps exactly onto ``breaks`` (ascending times inside ``(t0, t1)``, e.g. each joint's
    ``t_f``) and restarts there; 7th-order dense output at ``t_eval``.
    Returns ``(status, t_fail, quantity, n_rhs, n_accepted, n_rejected)``.
    """
    n = y0.shape[0]
    y = y0.copy()
    y_new = np.empty(n)
    yt = np.empty(n)
    f = np.empty(n)
    kk = np.empty((16, n))
    q = np.empty((7, n))
    aux = np.empty(out_aux.shape[1])
    scratch = np.empty(out_aux.shape[1])
    work = np.empty(16)
    held = np.zeros(1)          # the continuous loop: no held sample (zoh = 0)
    zoh = np.int64(0)           # runtime, as arm_rk4's (a literal 0 compiles arm_rhs twice)
    n_out = t_eval.shape[0]
    _rhs(kind, t0, y, f, plant, model, chain, refc, refs, mode, gains, aux, work, held, zoh)
    n_rhs = 1
    n_acc = 0
    n_rej = 0
    st, qi = _check(y, aux, bound)
    if st != STATUS_OK:
        return st, t0, qi, n_rhs, n_acc, n_rej
    j = 0
    while j < n_out and t_eval[j] <= t0:
        out_y[j, :] = y
        out_aux[j, :] = aux
        j += 1
    seg = 0
    seg_end = breaks[0] if breaks.shape[0] > 0 else t1
    # initial step (Hairer II.4)
    d0 = 0.0
    d1 = 0.0
    for i in range(n):
        sc = atol + abs(y[i]) * rtol
        d0 += (y[i] / sc) ** 2
        d1 += (f[i] / sc) ** 2
    d0 = math.sqrt(d0 / n)
    d1 = math.sqrt(d1 / n)
    ha = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    ha = min(ha, seg_end - t0)
    for i in range(n):
        yt[i] = y[i] + ha * f[i]
    _rhs(kind, t0 + ha, yt, kk[1], plant, model, chain, refc, refs, mode, gains, scratch, work,
         held, zoh)
    n_rhs += 1
    d2 = 0.0
    for i in range(n):
        sc = atol + abs(y[i]) * rtol
        d2 += ((kk[1, i] - f[i]) / sc) ** 2
    d2 = math.sqrt(d2 / n) / ha
    if d1 <= 1e-15 and d2 <= 1e-15:
        hb = max(1e-6, ha * 1e-3)
    else:
        hb = (0.01 / max(d1, d2)) ** (1.0 / 8.0)
    h_abs = min(min(100.0 * ha, hb), max_step)
    err_old = 1e-4
    n_steps = 0
    t = t0
    while t < t1:
        min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
        rejected = False
        while True:
            n_steps += 1
            if n_steps > max_steps:
                return STATUS_MAX_STEPS, t, n + 2, n_rhs, n_acc, n_rej
            if h_abs < min_step:
                return STATUS_STEP_UNDERFLOW, t, n + 2, n_rhs, n_acc, n_rej
            t_new = t + h_abs
            if t_new >= seg_end:
                t_new = seg_end
                # the step taken is the growth base (as scipy): clipped short steps onto
                # dense breaks (a tabulated plan's knots) must not grow h_abs without bound
                h_abs = t_new - t
            h = t_new - t
            for i in range(n):
                kk[0, i] = f[i]
            for stg in range(1, 12):
                _stage_sum(_D8_A, stg, kk, y, h, yt)
                _rhs(kind, t + _D8_C[stg] * h, yt, kk[stg], plant, model, chain, refc, refs,
                     mode, gains, scratch, work, held, zoh)
            for i in range(n):
                acc = 0.0
                for m in range(12):
                    acc += _D8_B[m] * kk[m, i]
                y_new[i] = y[i] + h * acc
            _rhs(kind, t_new, y_new, kk[12], plant, model, chain, refc, refs, mode, gains, aux,
                 work, held, zoh)
            n_rhs += 12
            e5n = 0.0
            e3n = 0.0
            for i in range(n):
                a5 = 0.0
                a3 = 0.0
                for m in range(13):
                    a5 += _D8_E5[m] * kk[m, i]
                    a3 += _D8_E3[m] * kk[m, i]
                sc = atol + rtol * max(abs(y[i]), abs(y_new[i]))
                e5n += (a5 / sc) ** 2
                e3n += (a3 / sc) ** 2
            if e5n == 0.0 and e3n == 0.0:
                err_norm = 0.0
            else:
                err_norm = abs(h) * e5n / math.sqrt((e5n + 0.01 * e3n) * n)
            if not math.isfinite(err_norm):
                err_norm = 1e10
            if err_norm < 1.0:
                if err_norm == 0.0:
                    factor = _MAX_FACTOR
                else:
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
        st, qi = _check(y_new, aux, bound)
        if st != STATUS_OK:
            return st, t_new, qi, n_rhs, n_acc, n_rej
        if j < n_out and t_eval[j] <= t_new:
            for stg in range(13, 16):
                _stage_sum(_D8_A, stg, kk, y, h, yt)
                _rhs(kind, t + _D8_C[stg] * h, yt, kk[stg], plant, model, chain, refc, refs,
                     mode, gains, scratch, work, held, zoh)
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
                    out_y[j, :] = y_new
                    out_aux[j, :] = aux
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
                    _rhs(kind, te, yt, kk[13], plant, model, chain, refc, refs, mode, gains,
                         scratch, work, held, zoh)
                    out_aux[j, :] = scratch
                j += 1
        t = t_new
        for i in range(n):
            y[i] = y_new[i]
            f[i] = kk[12, i]
        if t >= seg_end and t < t1:
            seg += 1
            seg_end = breaks[seg] if seg < breaks.shape[0] else t1
            _rhs(kind, t, y, f, plant, model, chain, refc, refs, mode, gains, scratch, work,
                 held, zoh)
            n_rhs += 1
    return STATUS_OK, t, -1, n_rhs, n_acc, n_rej


# ---------------------------------------------------------------------------------------
# Python-side packing and a standalone entry point
# ---------------------------------------------------------------------------------------
def pack_gains(controller, joint: int = 0) -> np.ndarray:
    """The 9 kernel gains of one controller for joint ``joint`` (``gains[0]`` = kind).

    Fixed-time NTSMC (kind 0), finite-time NTSMC (kind 1), or
    :class:`~flexjoint.control.pd_gravity.PDGravity` (kind 2: ``(2, k_p, k_d, g_j, B_j)``).
    """
    from flexjoint.control import FiniteTimeNTSMC, FixedTimeNTSMC
    from flexjoint.control.pd_feedforward import MotorPDFeedforward
    from flexjoint.control.pd_gravity import PDGravity
    from flexjoint.errors import InvalidParameterError

    if isinstance(controller, MotorPDFeedforward):
        def pick(a):
            return float(a[joint] if a.size > joint else a[-1])

        ff = 0.0 if controller.reference is None else 1.0
        return np.array([3.0, pick(controller.kp), pick(controller.kd), ff, 0.0, 0.0, 0.0,
                         0.0, 0.0])
    if isinstance(controller, PDGravity):
        b = controller.motor_inertia
        b = b[joint] if b.size > joint else b[-1]
        gg = controller.gravity
        g = gg[joint] if gg.size > joint else gg[-1]
        return np.array([2.0, controller.kp, controller.kd, float(g), float(b), 0.0, 0.0, 0.0,
                         0.0])
    if isinstance(controller, FixedTimeNTSMC):
        a, b = controller.fe1_coefficients
        return np.array([0.0, controller.alpha, controller.xi, a, b, controller.c,
                         controller.alpha_s, controller.k_s, math.log(controller.xi)])
    if isinstance(controller, FiniteTimeNTSMC):
        return np.array([1.0, controller.q1, controller.q2, controller.alpha1,
                         controller.alpha2, controller.kappa1, controller.kappa2,
                         controller.omega, 0.0])
    raise InvalidParameterError(
        f"the compiled arm kernels support FixedTimeNTSMC, FiniteTimeNTSMC and PDGravity, got "
        f"{type(controller).__name__}")


def compiled_trajectory(tr) -> bool:
    """Whether the compiled arm kernels evaluate ``tr``: a polynomial trajectory, or a
    :class:`~flexjoint.trajectories.shaping.ShapedTrajectory` of one (impulse train)."""
    from flexjoint.trajectories.polynomial import PolynomialTrajectory
    from flexjoint.trajectories.shaping import ShapedTrajectory

    if isinstance(tr, ShapedTrajectory):
        return isinstance(tr.base, PolynomialTrajectory)
    return isinstance(tr, PolynomialTrajectory)


def pack_plan(plan) -> tuple[np.ndarray, np.ndarray]:
    """``(refc (n, 5, m), refs (n, 4) or (n, 5 + 2p))`` of a plan of polynomial trajectories.

    A :class:`~flexjoint.trajectories.shaping.ShapedTrajectory` of a polynomial base packs the
    base in ``refc``/``refs[:, :4]`` and its impulses as ``refs[j, 4] = p`` followed by the
    pairs ``(t_i, A_i)`` (``p`` = the largest train of the plan; unshaped joints ``p = 0``).
    """
    from flexjoint.errors import InvalidParameterError
    from flexjoint.trajectories.shaping import ShapedTrajectory

    trajs = plan.trajectories
    if not all(compiled_trajectory(tr) for tr in trajs):
        raise InvalidParameterError(
            "the compiled arm kernels need a plan of polynomial trajectories "
            "(flat9, quintic, hotp, cubic) or of input-shaped polynomial trajectories")
    bases = [tr.base if isinstance(tr, ShapedTrajectory) else tr for tr in trajs]
    trains = [(np.asarray(tr.shaper.times, dtype=float), np.asarray(tr.shaper.amplitudes,
                                                                    dtype=float))
              if isinstance(tr, ShapedTrajectory) else None for tr in trajs]
    p = max((tt[0].size for tt in trains if tt is not None), default=0)
    m = max(tr.coefficients.size for tr in bases)
    refc = np.zeros((len(trajs), 5, m))
    refs = np.zeros((len(trajs), 4 if p == 0 else 5 + 2 * p))
    for j, tr in enumerate(bases):
        c = tr.coefficients
        for k in range(5):
            d = np.polynomial.polynomial.polyder(c, k) if k < c.size else np.zeros(1)
            refc[j, k, :d.size] = d
        refs[j, :4] = (tr.t_f, tr.start, tr.end, tr.amplitude)
        if trains[j] is not None:
            times, amps = trains[j]
            refs[j, 4] = times.size
            refs[j, 5:5 + 2 * times.size:2] = times
            refs[j, 6:6 + 2 * times.size:2] = amps
    return refc, refs


#: knot spacing of :func:`pack_tabulated_plan` [s]
TABULATE_STEP = 2e-3

# quintic Hermite on x in [0, 1]: coefficients = _HERMITE5 @ (y0, y0', y0'', y1, y1', y1'')
_HERMITE5 = np.linalg.inv(np.array([
    [1, 0, 0, 0, 0, 0], [0, 1, 0, 0, 0, 0], [0, 0, 2, 0, 0, 0],
    [1, 1, 1, 1, 1, 1], [0, 1, 2, 3, 4, 5], [0, 0, 2, 6, 12, 20]], dtype=float))


def pack_tabulated_plan(plan, t_end: float, step: float = TABULATE_STEP):
    """``(refc, refs, knots)`` of any plan with ``evaluate(t, 2) -> (3, m, n)`` as a C²
    piecewise quintic (Hermite: value, rate and acceleration matched at every knot).

    For plans the kernels cannot evaluate in closed form (the time-varying shaped plan):
    sampled on knots ``k·h`` (``h ≈ step``) up to ``t_end`` (the plan must be at rest there:
    it is held outside). Interpolation error ``≲ h⁶ max|q⁽⁶⁾|/46080`` in the angle; the third
    and fourth derivatives are piecewise, so the ``exact`` motor reference is not offered.
    """
    from flexjoint.errors import InvalidParameterError

    t_end = float(t_end)
    if not (np.isfinite(t_end) and t_end > 0.0):
        raise InvalidParameterError(f"t_end must be > 0 s, got {t_end!r}")
    nseg = max(1, int(math.ceil(t_end / step)))
    h = t_end / nseg
    knots = np.arange(nseg + 1) * h
    ev = np.asarray(plan.evaluate(knots, 2), dtype=float)        # (3, nseg + 1, n)
    n = ev.shape[-1]
    refc = np.zeros((n, 5, 6 * nseg))
    refs = np.zeros((n, 6))
    for j in range(n):
        y = ev[:, :, j]
        rows = np.stack([y[0, :-1], h * y[1, :-1], h * h * y[2, :-1],
                         y[0, 1:], h * y[1, 1:], h * h * y[2, 1:]])      # (6, nseg)
        coef = (_HERMITE5 @ rows).T                                        # (nseg, 6)
        refc[j, 0, :] = coef.reshape(-1)
        refs[j] = (t_end, y[0, 0], y[0, -1], y[0, -1] - y[0, 0], -float(nseg), h)
    return refc, refs, knots


def pack_model_chain(plant, model) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(plant_params, model_params, chain)`` of two URDF arms for :func:`chain_rhs`.

    Same links (``plant.links`` and ``model.links`` the same file and payload): one chain.
    Otherwise (a payload-scaled plant) both chains back to back, the model's offset appended
    to ``model_params`` (the model's motor reference is computed on the model's links).
    """
    from flexjoint._compiled.chain import pack_chain

    pp, mp = pack_joint_parameters(plant), pack_joint_parameters(model)
    chain = pack_chain(plant.links)
    a, b = plant.links, model.links
    if a is b or (getattr(a, "path", None) == getattr(b, "path", None)
                  and getattr(a, "payload_scale", 1.0) == getattr(b, "payload_scale", 1.0)):
        return pp, mp, chain
    mchain = pack_chain(b)
    return pp, np.append(mp, float(chain.size)), np.concatenate([chain, mchain])


def pack_joint_parameters(arm) -> np.ndarray:
    """``(K, B, D, D_l, F_m, torque_limit)`` (6n) of any arm, for the URDF-chain kernel."""
    return np.concatenate([arm.K, arm.B, arm.D, arm.D_l, arm.F_m, arm.torque_limit]).astype(float)


def run_arm(arm, plan, controllers, *, mode: str = "exact", t_end: float, model=None,
            method: str = "dop853", t_eval=None, x0=None, dt: float = 1e-4,
            rtol: float = 1e-10, atol: float = 1e-10, max_step: float = math.inf,
            max_steps: int = 10_000_000, bound: float = 1e6) -> dict:
    """Closed loop of an elastic-joint arm with per-joint NTSMC, compiled (standalone entry).

    ``Planar2Links`` use the closed-form kernel (exact motor reference by jets);
    ``URDFLinks`` the compiled serial-chain dynamics of :mod:`flexjoint._compiled.chain`
    (motor reference derivatives by 5-point stencils in time, ``CHAIN_FD_STEP``).

    Parameters
    ----------
    arm : ElasticJointArm
        True plant.
    plan : JointSpacePlan
        Polynomial link plans, one per joint.
    controllers : Controller or sequence of n
        Fixed-time or finite-time NTSMC (one for all joints, or one per joint).
    mode : {"exact", "static", "none"}
        Motor reference (see the module docstring).
    t_end : float
        Final time [s] (start 0).
    model : ElasticJointArm, optional
        The controller's model (default: ``arm``; for URDF arms only its per-joint
        parameters may differ, the links are the plant's).
    method : {"dop853", "rk4"}
        Adaptive DOP853 (``rtol``, ``atol``, ``max_step``) or fixed-step RK4 (``dt``).
    t_eval : array_like, optional
        Output times (default: 1001 points; RK4: rounded to the grid).
    x0 : array_like, shape (4n,) or (5n,), optional
        Initial state (default: at rest on the reference at t = 0).

    Returns
    -------
    dict with ``t``, ``y`` (m, 5n) = (q, q̇, θ, θ̇, z), ``aux`` (m, 4n) = (τ before
    saturation, s, e1, e2), ``status``, ``message``, ``n_rhs``.
    """
    from flexjoint._compiled.chain import pack_chain
    from flexjoint._compiled.closed_loop import STATUS_MESSAGES
    from flexjoint.errors import InvalidParameterError
    from flexjoint.models.links import Planar2Links, URDFLinks
    from flexjoint.trajectories.arm_feedforward import ArmMotorReference

    if mode not in MODE_CODES:
        raise InvalidParameterError(f"mode must be one of {', '.join(MODE_CODES)}, got {mode!r}")
    model = arm if model is None else model
    n = arm.n_joints
    if plan.n_joints != n or model.n_joints != n:
        raise InvalidParameterError(
            f"plan ({plan.n_joints}), model ({model.n_joints}) and arm ({n}) joint counts differ")
    if isinstance(arm.links, Planar2Links):
        kind = 0
        plant_p, model_p = pack_planar2(arm), pack_planar2(model)
        chain = np.zeros(1)
        if mode == "exact" and np.any(model.D != 0.0):
            raise InvalidParameterError("the exact reference needs joint damping D = 0")
    elif isinstance(arm.links, URDFLinks):
        kind = 1
        plant_p, model_p = pack_joint_parameters(arm), pack_joint_parameters(model)
        chain = pack_chain(arm.links)
    else:
        raise InvalidParameterError(
            f"no compiled kernel for links of type {type(arm.links).__name__}")
    ctrls = list(controllers) if isinstance(controllers, (list, tuple)) else [controllers] * n
    if len(ctrls) != n:
        raise InvalidParameterError(f"give 1 or {n} controllers, got {len(ctrls)}")
    gains = np.stack([pack_gains(c, j) for j, c in enumerate(ctrls)])
    refc, refs = pack_plan(plan)
    if x0 is None:
        x0 = ArmMotorReference(model, plan, "static" if mode == "none" else mode).initial_state()
        if mode == "none":
            x0[2 * n:] = x0[:2 * n]
    x0 = np.asarray(x0, dtype=float)
    ny = 5 * n
    y0 = np.zeros(ny)
    y0[:x0.size] = x0
    if t_eval is None:
        t_eval = np.linspace(0.0, t_end, 1001)
    t_eval = np.asarray(t_eval, dtype=float)
    code = MODE_CODES[mode]
    if method == "dop853":
        out_y = np.zeros((t_eval.size, ny))
        out_aux = np.zeros((t_eval.size, 4 * n))
        breaks = np.unique([tr.t_f for tr in plan.trajectories if 0.0 < tr.t_f < t_end])
        st, t_fail, qi, n_rhs, n_acc, n_rej = arm_dop853(
            kind, plant_p, model_p, chain, refc, refs, code, gains, y0, 0.0, float(t_end),
            t_eval, breaks.astype(float), float(rtol), float(atol), float(max_step),
            int(max_steps), float(bound), out_y, out_aux)
        t_out = t_eval
    elif method == "rk4":
        n_steps = int(round(t_end / dt))
        keep = np.unique(np.clip(np.rint(t_eval / dt).astype(np.int64), 0, n_steps))
        out_y = np.zeros((keep.size, ny))
        out_aux = np.zeros((keep.size, 4 * n))
        st, t_fail, qi, n_rhs = arm_rk4(kind, plant_p, model_p, chain, refc, refs, code, gains,
                                        y0, 0.0, float(dt), n_steps, keep, float(bound), out_y,
                                        out_aux, 0)
        t_out = keep * dt
    else:
        raise InvalidParameterError(f"method must be 'dop853' or 'rk4', got {method!r}")
    return {"t": t_out, "y": out_y, "aux": out_aux, "status": int(st),
            "message": STATUS_MESSAGES.get(int(st), "unknown"), "t_fail": float(t_fail),
            "n_rhs": int(n_rhs)}


def run_planar2(arm, plan, controllers, **kwargs) -> dict:
    """:func:`run_arm` for a planar2 arm (kept for callers of the first version)."""
    from flexjoint.errors import InvalidParameterError
    from flexjoint.models.links import Planar2Links

    if not isinstance(arm.links, Planar2Links):
        raise InvalidParameterError("run_planar2 needs Planar2Links; use run_arm")
    return run_arm(arm, plan, controllers, **kwargs)
