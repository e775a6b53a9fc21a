"""Compiled digital loop of the single joint: measurement chain, observer, delay, limits,
motor friction (issue 27); batched over runs (``numba.prange``).

The sampled loop of :func:`flexjoint._compiled.closed_loop.rk4_zoh_integrate` with, at each
sample ``k`` (every ``hold`` RK4 substeps of ``dt``):

1. measurement ``θ̃ = Q_m(θ + ν_θ)``, ``q̃ = Q_l(q + ν_q)`` (``Q(x) = Δ⌊x/Δ + ½⌋``, Δ = 0: none;
   ``noise[k]`` pre-drawn, already scaled), rate exact or ``(θ̃_k − θ̃_{k−1})/T``;
2. full sensing, or the observer: predict (linear ``Φ x̂ + Γ τ`` or RK4 of the nonlinear
   model over the sample), correct with ``M (θ̃ − θ̄)``;
3. the law (:func:`~flexjoint._compiled.closed_loop.fixed_time_law` /
   :func:`~flexjoint._compiled.closed_loop.finite_time_law`) at the measured/estimated state;
4. the torque through a ring buffer of ``d + 1`` (delay), the rate limit and the saturation,
   then held while RK4 integrates the plant with motor friction
   ``τ_f = b θ̇ + (F_c + (F_s − F_c) e^{−(θ̇/v_s)²}) tanh(θ̇/v_t)``, each substep split into
   ``refine`` equal RK4 steps (the friction's slope; 1 without friction).

With the ideal chain (``iface`` all zeros/inf, ``refine = 1``, no friction) every operation
is the one of ``rk4_zoh_integrate``, in the same order: the two agree bit for bit (tested).

Packed per run
--------------
fric : float64[5]   ``(b, F_c, F_s, v_s, v_t)``; ``b = F_c = F_s = 0``: no friction.
iface : float64[IFACE_N]  see the ``IF_*`` indices.
obs : float64[4, 6]  ``[Φ | Γ | M]``; ``model`` float64[4] ``(K̂, Ĵ_m, Ĵ_l, M̂gl)``.
noise : float64[S, 2]  (θ, q) noise per sample (S = 1 and ``IF_NOISE = 0``: none).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from flexjoint._compiled.arm import _check as _arm_check
from flexjoint._compiled.arm import _rhs as _arm_rhs
from flexjoint._compiled.closed_loop import (
    KIND_FIXED_TIME,
    N_STATE,
    STATUS_OK,
    _check_state,
    disturbance_eval,
    finite_time_law,
    fixed_time_law,
    reference_eval,
)

IF_DELAY = 0
IF_MOTOR_Q = 1      # motor encoder quantum [rad] (0: exact)
IF_LINK_Q = 2
IF_VEL_DIFF = 3     # 1: backward difference
IF_NOISE = 4        # 1: add noise[k]
IF_TAU_MAX = 5      # inf: none
IF_RATE_MAX = 6     # [N·m/s], inf: none
IF_OBSERVER = 7     # 0: full sensing, 1: linear observer, 2: nonlinear observer
IF_REFINE = 8       # RK4 steps per substep (friction)
IFACE_N = 9


@njit(cache=True, inline="always")
def friction_torque(v, fr):
    """Motor friction τ_f(θ̇) [N·m] (module docstring)."""
    x = v / fr[3]
    return fr[0] * v + (fr[1] + (fr[2] - fr[1]) * math.exp(-x * x)) * math.tanh(v / fr[4])


@njit(cache=True)
def _plant_f(y, tau, d, plant, fr, has_fr, out):
    eta = y[0]
    spring = plant[0] * (y[2] - eta)
    out[0] = y[1]
    out[1] = (spring - plant[3] * math.sin(eta)) / plant[2]
    out[2] = y[3]
    if has_fr:
        out[3] = (tau + d - spring - friction_torque(y[3], fr)) / plant[1]
    else:
        out[3] = (tau + d - spring) / plant[1]


@njit(cache=True)
def _rk4_steps(y, tau, d, plant, fr, has_fr, h, n, k1, k2, k3, k4, yt):
    """``n`` RK4 steps of ``h`` of :func:`_plant_f` with the held ``tau`` and ``d``, in
    place: the true plant (with its friction) and, with ``d = 0`` and no friction, the
    controller's model (the nonlinear observer's prediction)."""
    for _ in range(n):
        _plant_f(y, tau, d, plant, fr, has_fr, k1)
        for i in range(4):
            yt[i] = y[i] + 0.5 * h * k1[i]
        _plant_f(yt, tau, d, plant, fr, has_fr, k2)
        for i in range(4):
            yt[i] = y[i] + 0.5 * h * k2[i]
        _plant_f(yt, tau, d, plant, fr, has_fr, k3)
        for i in range(4):
            yt[i] = y[i] + h * k3[i]
        _plant_f(yt, tau, d, plant, fr, has_fr, k4)
        for i in range(4):
            y[i] = y[i] + (h / 6.0) * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])


@njit(cache=True, inline="always")
def _quantise(x, dq):
    if dq > 0.0:
        return dq * math.floor(x / dq + 0.5)
    return x


@njit(cache=True)
def digital_integrate(plant, fric, refc, refs, gains, dist, step_time, y0, t0, dt, n_steps,
                      keep, bound, out_y, out_aux, out_est, hold, iface, obs, model, noise):
    """One run of the digital loop (module docstring). ``out_aux[j] = (τ applied, s, e1, e2)``
    (the law's view: measured/estimated errors) and ``out_est[j] = (q, q̇, θ, θ̇)`` as the
    law saw them (the estimate, or the measurement with q̇ = 0) at the last sample.

    Returns ``(status, t_fail, quantity, n_samples)``.
    """
    n = N_STATE
    y = np.empty(n)
    yt = np.empty(4)
    k1 = np.empty(4)
    k2 = np.empty(4)
    k3 = np.empty(4)
    k4 = np.empty(4)
    xh = np.zeros(4)
    xb = np.zeros(4)
    for i in range(n):
        y[i] = y0[i]
    has_fr = fric[0] != 0.0 or fric[1] != 0.0 or fric[2] != 0.0
    # the model's prediction has no friction: a runtime False (a literal False would compile
    # _rk4_steps and _plant_f a second time)
    no_fr = np.bool_(False)
    delay = int(iface[IF_DELAY])
    mq = iface[IF_MOTOR_Q]
    lq = iface[IF_LINK_Q]
    vel_diff = iface[IF_VEL_DIFF] != 0.0
    use_noise = iface[IF_NOISE] != 0.0
    tau_max = iface[IF_TAU_MAX]
    rate_max = iface[IF_RATE_MAX]
    okind = int(iface[IF_OBSERVER])
    refine = int(iface[IF_REFINE])
    buf = np.zeros(delay + 1)
    T = hold * dt
    kind = KIND_FIXED_TIME if gains[0] == 0.0 else 1
    kr = plant[4] / plant[5]
    j = 0
    n_keep = keep.shape[0]
    tau = s = e1 = e2 = d = zd = 0.0
    tau_prev = 0.0
    th_prev = 0.0
    th_m = q_m = thd_m = 0.0
    ks = 0
    h = dt / refine
    for k in range(n_steps + 1):
        t = t0 + dt * k
        if k % hold == 0:
            # 1. measure
            th_m = y[2]
            q_m = y[0]
            if use_noise:
                th_m = th_m + noise[ks, 0]
                q_m = q_m + noise[ks, 1]
            th_m = _quantise(th_m, mq)
            q_m = _quantise(q_m, lq)
            if vel_diff:
                thd_m = (th_m - th_prev) / T if ks > 0 else 0.0
            else:
                thd_m = y[3]
            th_prev = th_m
            # 2. sensing
            if okind == 0:
                x1 = q_m
                x3 = th_m
                x4 = thd_m
            else:
                if ks == 0:
                    xb[0] = th_m
                    xb[1] = 0.0
                    xb[2] = th_m
                    xb[3] = 0.0
                elif okind == 1:
                    for i in range(4):
                        acc = obs[i, 4] * tau_prev
                        for m in range(4):
                            acc += obs[i, m] * xh[m]
                        xb[i] = acc
                else:
                    for i in range(4):
                        xb[i] = xh[i]
                    _rk4_steps(xb, tau_prev, 0.0, model, fric, no_fr, dt, hold, k1, k2, k3,
                               k4, yt)
                nu = th_m - xb[2]
                for i in range(4):
                    xh[i] = xb[i] + obs[i, 5] * nu
                x1 = xh[0]
                x3 = xh[2]
                x4 = xh[3]
            # 3. the law (the operations of closed_loop_rhs_k)
            r, rd, rdd = reference_eval(t, refc, refs)
            e1 = r - x3
            e2 = rd - x4
            phi = kr * (x3 - x1) + rdd
            if kind == KIND_FIXED_TIME:
                u, s = fixed_time_law(e1, e2, phi, gains[1], gains[2], gains[3], gains[4],
                                      gains[5], gains[6], gains[7], gains[8])
                zd = 0.0
            else:
                u, s, zd = finite_time_law(e1, e2, y[4], phi, gains[1], gains[2], gains[3],
                                           gains[4], gains[5], gains[6], gains[7])
            tc = -plant[5] * u
            # 4. actuate: delay, rate limit, saturation
            if delay == 0:
                tau = tc
            else:
                buf[ks % (delay + 1)] = tc
                tau = buf[(ks - delay) % (delay + 1)] if ks >= delay else 0.0
            if rate_max < math.inf:
                dm = rate_max * T
                if tau > tau_prev + dm:
                    tau = tau_prev + dm
                elif tau < tau_prev - dm:
                    tau = tau_prev - dm
            if tau_max < math.inf:
                if tau > tau_max:
                    tau = tau_max
                elif tau < -tau_max:
                    tau = -tau_max
            tau_prev = tau
            d = disturbance_eval(t, dist, t >= step_time)
            ks += 1
        st, q = _check_state(y, tau, bound)
        if st != STATUS_OK:
            return st, t, q, ks
        if j < n_keep and keep[j] == k:
            for i in range(n):
                out_y[j, i] = y[i]
            out_aux[j, 0] = tau
            out_aux[j, 1] = s
            out_aux[j, 2] = e1
            out_aux[j, 3] = e2
            if okind == 0:
                out_est[j, 0] = q_m
                out_est[j, 1] = 0.0
                out_est[j, 2] = th_m
                out_est[j, 3] = thd_m
            else:
                for i in range(4):
                    out_est[j, i] = xh[i]
            j += 1
        if k == n_steps:
            break
        _rk4_steps(y, tau, d, plant, fric, has_fr, h, refine, k1, k2, k3, k4, yt)
        y[4] = y[4] + dt * zd
    return STATUS_OK, t0 + n_steps * dt, -1, ks


@njit(cache=True, parallel=True)
def digital_batch(plants, frics, refcs, refss, gainss, dists, step_times, y0s, t0, dt,
                  n_steps, keep, bound, out_y, out_aux, out_est, hold, ifaces, obss, models,
                  noises, status, t_fail, quantity, n_samples):
    """:func:`digital_integrate` for every row of the per-run arrays (parallel)."""
    for r in prange(plants.shape[0]):
        st, tf_, qq, ns = digital_integrate(
            plants[r], frics[r], refcs[r], refss[r], gainss[r], dists[r], step_times[r],
            y0s[r], t0, dt, n_steps, keep, bound, out_y[r], out_aux[r], out_est[r], hold,
            ifaces[r], obss[r], models[r], noises[r])
        status[r] = st
        t_fail[r] = tf_
        quantity[r] = qq
        n_samples[r] = ns


# ---------------------------------------------------------------------------------------
# elastic-joint arms (planar2 closed form and URDF chains): full sensing
# ---------------------------------------------------------------------------------------
@njit(cache=True)
def _arm_f(kind, t, y, dy, plant, model, chain, refc, refs, mode, gains, aux, work, held,
           frics, has_fr, Bp, nj):
    """The arm's right-hand side with the held torque, minus the motor friction."""
    _arm_rhs(kind, t, y, dy, plant, model, chain, refc, refs, mode, gains, aux, work, held,
             np.int64(1))
    if has_fr:
        for j in range(nj):
            dy[3 * nj + j] -= friction_torque(y[3 * nj + j], frics[j]) / Bp[j]


@njit(cache=True)
def arm_digital_rk4(kind, plant, model, chain, refc, refs, mode, gains, y0, t0, dt, n_steps,
                    keep, bound, out_y, out_aux, out_est, hold, iface, frics, Bp, noise, obsM,
                    xinit, obsL):
    """The digital loop of an elastic-joint arm with full sensing (module docstring, steps
    1, 3, 4 per joint; the law of :func:`flexjoint._compiled.arm.arm_rhs` evaluated at the
    measured state, link rates by difference too). With the ideal chain the operations of
    :func:`flexjoint._compiled.arm.arm_rk4` (``hold >= 1``). ``frics`` (n, 5), ``Bp`` (n,)
    the plant's motor inertias, ``noise`` (S, 2n) (θ then q per joint).
    ``out_est[j] = (q̃, q̇̃, θ̃, θ̇̃)`` per joint as the law saw them.
    ``IF_OBSERVER = 2``: motor-side sensing through the nonlinear observer — predict with
    RK4 of the *model* (``model`` as the plant of :func:`arm_rhs`) under the torques applied
    over the period, correct with ``obsM`` (4n, n) times the motor-angle innovation; the
    estimate starts at ``xinit`` (4n). ``IF_OBSERVER = 1``: the Luenberger observer, the
    prediction ``x̄ = x* + Φ(x̂ − x*) + Γ(τ − τ*)`` of the model linearised at rest, packed
    ``obsL = [Φ (4n) | Γ (n) | x* | τ* (first n rows)]``, the same correction.

    Returns ``(status, t_fail, quantity, n_samples)``.
    """
    n = y0.shape[0]
    nj = n // 5
    y = y0.copy()
    ym = y0.copy()
    yt = np.empty(n)
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    aux = np.empty(out_aux.shape[1])
    scratch = np.empty(out_aux.shape[1])
    work = np.empty(16)
    held = np.zeros(2 * nj)
    delay = int(iface[IF_DELAY])
    mq = iface[IF_MOTOR_Q]
    lq = iface[IF_LINK_Q]
    vel_diff = iface[IF_VEL_DIFF] != 0.0
    use_noise = iface[IF_NOISE] != 0.0
    tau_max = iface[IF_TAU_MAX]
    rate_max = iface[IF_RATE_MAX]
    buf = np.zeros((delay + 1, nj))
    tau_prev = np.zeros(nj)
    th_prev = np.zeros(nj)
    q_prev = np.zeros(nj)
    has_fr = np.bool_(False)    # a runtime bool (a literal False compiles _arm_f twice)
    for j in range(nj):
        if frics[j, 0] != 0.0 or frics[j, 1] != 0.0 or frics[j, 2] != 0.0:
            has_fr = True
    T = hold * dt
    okind = int(iface[IF_OBSERVER])
    xe = y0.copy()
    xb = y0.copy()
    nu = np.zeros(nj)
    ks = 0
    jj = 0
    for k in range(n_steps + 1):
        t = t0 + k * dt
        if k % hold == 0:
            if okind != 0:
                for j in range(nj):
                    th_m = y[2 * nj + j]
                    if use_noise:
                        th_m = th_m + noise[ks, j]
                    nu[j] = _quantise(th_m, mq)
                if ks == 0:
                    for i in range(4 * nj):
                        xe[i] = xinit[i]
                elif okind == 1:
                    for i in range(4 * nj):
                        acc = obsL[i, 5 * nj]
                        for m in range(4 * nj):
                            acc += obsL[i, m] * (xe[m] - obsL[m, 5 * nj])
                        for j in range(nj):
                            acc += obsL[i, 4 * nj + j] * (tau_prev[j] - obsL[j, 5 * nj + 1])
                        xb[i] = acc
                    for j in range(nj):
                        nu[j] = nu[j] - xb[2 * nj + j]
                    for i in range(4 * nj):
                        acc = xb[i]
                        for j in range(nj):
                            acc += obsM[i, j] * nu[j]
                        xe[i] = acc
                else:
                    for i in range(n):
                        xb[i] = xe[i]
                    for _ in range(hold):       # RK4 of the model under the applied torque
                        _arm_rhs(kind, t, xb, k1, model, model, chain, refc, refs, mode, gains,
                                 scratch, work, held, np.int64(1))
                        for i in range(n):
                            yt[i] = xb[i] + 0.5 * dt * k1[i]
                        _arm_rhs(kind, t, yt, k2, model, model, chain, refc, refs, mode, gains,
                                 scratch, work, held, np.int64(1))
                        for i in range(n):
                            yt[i] = xb[i] + 0.5 * dt * k2[i]
                        _arm_rhs(kind, t, yt, k3, model, model, chain, refc, refs, mode, gains,
                                 scratch, work, held, np.int64(1))
                        for i in range(n):
                            yt[i] = xb[i] + dt * k3[i]
                        _arm_rhs(kind, t, yt, k4, model, model, chain, refc, refs, mode, gains,
                                 scratch, work, held, np.int64(1))
                        for i in range(n):
                            xb[i] += dt / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
                    for j in range(nj):
                        nu[j] = nu[j] - xb[2 * nj + j]
                    for i in range(4 * nj):
                        acc = xb[i]
                        for j in range(nj):
                            acc += obsM[i, j] * nu[j]
                        xe[i] = acc
                for i in range(4 * nj):
                    ym[i] = xe[i]
                for j in range(nj):
                    ym[4 * nj + j] = y[4 * nj + j]
            for j in range(nj if okind == 0 else 0):
                th_m = y[2 * nj + j]
                q_m = y[j]
                if use_noise:
                    th_m = th_m + noise[ks, j]
                    q_m = q_m + noise[ks, nj + j]
                th_m = _quantise(th_m, mq)
                q_m = _quantise(q_m, lq)
                if vel_diff:
                    thd_m = (th_m - th_prev[j]) / T if ks > 0 else 0.0
                    qd_m = (q_m - q_prev[j]) / T if ks > 0 else 0.0
                else:
                    thd_m = y[3 * nj + j]
                    qd_m = y[nj + j]
                th_prev[j] = th_m
                q_prev[j] = q_m
                ym[j] = q_m
                ym[nj + j] = qd_m
                ym[2 * nj + j] = th_m
                ym[3 * nj + j] = thd_m
                ym[4 * nj + j] = y[4 * nj + j]
            _arm_rhs(kind, t, ym, k1, plant, model, chain, refc, refs, mode, gains, aux, work,
                     held, np.int64(0))
            slot = ks % (delay + 1)
            for j in range(nj):
                tc = aux[j]
                if delay == 0:
                    tau = tc
                else:
                    buf[slot, j] = tc
                    tau = buf[(ks - delay) % (delay + 1), j] if ks >= delay else 0.0
                if rate_max < math.inf:
                    dm = rate_max * T
                    if tau > tau_prev[j] + dm:
                        tau = tau_prev[j] + dm
                    elif tau < tau_prev[j] - dm:
                        tau = tau_prev[j] - dm
                if tau_max < math.inf:
                    if tau > tau_max:
                        tau = tau_max
                    elif tau < -tau_max:
                        tau = -tau_max
                tau_prev[j] = tau
                held[j] = tau
                held[nj + j] = k1[4 * nj + j]
            ks += 1
        _arm_f(kind, t, y, k1, plant, model, chain, refc, refs, mode, gains, aux, work, held,
               frics, has_fr, Bp, nj)
        st, qi = _arm_check(y, aux, bound)
        if st != STATUS_OK:
            return st, t, qi, ks
        if jj < keep.shape[0] and keep[jj] == k:
            out_y[jj, :] = y
            out_aux[jj, :] = aux
            for i in range(4 * nj):
                out_est[jj, i] = ym[i]
            jj += 1
        if k == n_steps:
            break
        th = t + 0.5 * dt
        for i in range(n):
            yt[i] = y[i] + 0.5 * dt * k1[i]
        _arm_f(kind, th, yt, k2, plant, model, chain, refc, refs, mode, gains, scratch, work,
               held, frics, has_fr, Bp, nj)
        for i in range(n):
            yt[i] = y[i] + 0.5 * dt * k2[i]
        _arm_f(kind, th, yt, k3, plant, model, chain, refc, refs, mode, gains, scratch, work,
               held, frics, has_fr, Bp, nj)
        for i in range(n):
            yt[i] = y[i] + dt * k3[i]
        _arm_f(kind, t + dt, yt, k4, plant, model, chain, refc, refs, mode, gains, scratch,
               work, held, frics, has_fr, Bp, nj)
        for i in range(n):
            y[i] += dt / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
    return STATUS_OK, t0 + n_steps * dt, -1, ks
