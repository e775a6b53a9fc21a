"""Compiled batch kernels of the studies: closed loop + metrics reduced while integrating.

The kernels of :mod:`flexjoint._compiled.closed_loop` write every saved step of every run
into ``(B, N, 9)`` buffers that the caller then reduces to metrics. A Monte Carlo study needs
only six numbers per run, so the kernels here reduce them *on the fly* (nothing but
``(B, 6)`` metrics leaves the kernel) and evaluate the disturbance more cheaply. They do not
replace the kernels of ``closed_loop.py`` (``flexjoint reproduce`` and ``simulate`` keep
theirs, unchanged); they integrate the same closed loop (the law, plan and plant functions
are the ones of ``closed_loop.py``, imported, not copied) with the same schemes:

* :func:`study_rk4_batch`: classical RK4 at a fixed step with the law at every stage, the
  scheme of ``simulate(..., solver="rk4-compiled")`` (what ``solver="auto"`` picks for the
  finite-time law). The reference and the disturbance are evaluated once per *distinct*
  stage time (RK4 has two new stage times per step: ``t + h/2`` and ``t + h``; ``t`` is the
  previous step's end), i.e. twice instead of four times per step.
  The law is a compile-time constant of the kernel (one specialisation per law) and
  ``K̂/Ĵ_m`` is divided once per run, not per stage: the same numbers, ~25 % less time.
* :func:`study_dop853_batch`: ``simulate(solver="auto")``'s integrator for the fixed-time
  law, :func:`closed_loop.dop853_integrate` itself (DOP853, ``rms5`` error norm, 7th-order
  dense output, restarts at ``t_f`` and the disturbance step) on the comb disturbance
  (``dkind=DIST_COMB``); the states on the metric grid go to a per-run work array and are
  folded into the metrics with the law at each grid point.

The disturbance (:func:`comb_disturbance`)
------------------------------------------
A study's band-limited noise is ``m`` equal-amplitude sinusoids on *equally spaced*
frequencies ``ω_k = ω_0 + k Δω``. Their sum is evaluated as
``A Im(e^{iω_0 t} Σ_k P_k w^k)`` with ``P_k = e^{iφ_k}`` and ``w = e^{iΔω t}`` (Horner in the
complex ``w``): two :func:`closed_loop.sincos` and ``m`` complex multiply-adds per time
instead of ``m`` ``sin`` calls (it lives in ``closed_loop.py``, which the DOP853 kernel
needs). The RK4 kernel rotates the phasors by a half-step instead (:func:`_phasor_step`).
The same number in exact arithmetic; in floating point the difference to the
direct sum is below ``1e-13`` N·m for the default 16 components over 6 s (tested; the direct
sum's own argument rounding ``|ω t| · 2^-53`` is of the same order).

Packed study disturbance row ``(9 + 2m,)``::

    (A_step, t_step, A_sin, ω_sin, φ_sin, A_noise, ω_0, Δω, m, cos φ_0..φ_{m-1},
     sin φ_0..φ_{m-1})

The metrics (per run, ``out_m[r]``, :data:`N_METRICS` = 6, the order of
:data:`flexjoint.simulation.reduce.METRICS`: residual, convergence time, peak ``|τ|``,
max ``|e1|``, IAE, chattering) are those of :mod:`flexjoint.simulation.reduce` on the grid
``t_j`` (the step grid, the sample instants of :func:`study_zoh`, or ``t_eval``):
residual = ``(max E − min E)/2`` over ``t_j >= t_f`` with ``E = η − ϑ``; convergence time =
``t_{k+1}`` for the last ``k`` with ``|e1(t_k)| >= tol`` (``t_0`` if none, ``nan`` if ``k`` is
the last point); peak ``|τ|`` and ``max |e1|`` over the grid; IAE ``h (Σ|e1_j| − (|e1_0| +
|e1_N|)/2)``; chattering = RMS of ``τ_j − τ_{j−1}`` over the pairs with ``t_{j−1} >= t_f``.
A grid point outside the physical envelope (``|η − r| > π + |η_0 − r(t0)|`` or
``|η − ϑ| > π + |η_0 − ϑ_0|``) ends the run with status 2 (DIVERGED). A failed run
(status ≠ 0) has ``nan`` metrics.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from flexjoint._compiled.closed_loop import (
    _COMB_HEAD,
    DIST_COMB,
    DOP853_NORM_RMS5,
    KIND_FINITE_TIME,
    KIND_FIXED_TIME,
    N_STATE,
    STATUS_OK,
    STATUS_OUT_OF_BOUND,
    _check_state,
    _plant_rhs,
    comb_disturbance,
    dop853_integrate,
    finite_time_law,
    fixed_time_law,
    reference_eval,
)

__all__ = [
    "comb_disturbance",
    "pack_comb",
    "study_rk4",
    "study_dop853",
    "study_rk4_batch",
    "study_dop853_batch",
    "study_zoh",
    "study_zoh_batch",
    "N_METRICS",
]

N_METRICS = 6
#: the physical envelope [rad] (the driver's ``ENVELOPE_RAD``): a grid point with
#: ``|q − r| > π + |q0 − r(t0)|`` or ``|q − θ| > π + |q0 − θ0|`` ends the run DIVERGED
ENVELOPE_RAD = math.pi
#: ``quantity`` codes of an envelope exit (after the state indices 0..6 of closed_loop)
Q_LINK_ERROR = 7
Q_DEFLECTION = 8


def pack_comb(step_amplitude, step_time, sin_amplitude, sin_frequency, sin_phase,
              noise_amplitude, noise_frequencies, noise_phases) -> np.ndarray:
    """Study disturbance rows ``(B, 9 + 2m)`` (see the module docstring), vectorised.

    ``noise_frequencies`` (m,) [rad/s] must be equally spaced (relative 1e-12), as
    ``linspace`` makes them; the others are per run (B,) or scalars, ``noise_phases`` (B, m).
    """
    step = np.asarray(step_amplitude, dtype=float).reshape(-1)
    B = step.size
    w = np.asarray(noise_frequencies, dtype=float).reshape(-1)
    m = w.size
    ph = np.asarray(noise_phases, dtype=float).reshape(B, m)
    dw = (w[-1] - w[0]) / (m - 1) if m > 1 else 0.0
    if m > 2 and not np.allclose(np.diff(w), dw, rtol=1e-12, atol=0.0):
        raise ValueError("noise frequencies must be equally spaced for the comb evaluation")
    D = np.empty((B, _COMB_HEAD + 2 * m))
    D[:, 0] = step
    D[:, 1] = step_time
    D[:, 2] = sin_amplitude
    D[:, 3] = sin_frequency
    D[:, 4] = sin_phase
    D[:, 5] = noise_amplitude
    D[:, 6] = w[0] if m else 0.0
    D[:, 7] = dw
    D[:, 8] = m
    D[:, _COMB_HEAD:_COMB_HEAD + m] = np.cos(ph)
    D[:, _COMB_HEAD + m:] = np.sin(ph)
    return D


#: half-steps between two direct evaluations of the rotated phasors (:func:`_phasor_step`)
ANCHOR = 256


@njit(cache=True)
def _phasor_setup(dist, hdt, amp, om, ph, rr, ri):
    """Components ``(A_k, ω_k, φ_k)`` of a study row (sinusoid first, then the noise) and
    the rotation ``e^{iω_k hdt}`` of one half-step. Returns the number of components."""
    n = 0
    if dist[2] != 0.0:
        amp[0] = dist[2]
        om[0] = dist[3]
        ph[0] = dist[4]
        n = 1
    m = int(dist[8])
    if dist[5] != 0.0:
        for k in range(m):
            amp[n] = dist[5]
            om[n] = dist[6] + k * dist[7]
            # φ_k from its (cos, sin): the packed row keeps both
            ph[n] = math.atan2(dist[_COMB_HEAD + m + k], dist[_COMB_HEAD + k])
            n += 1
    for k in range(n):
        rr[k] = math.cos(om[k] * hdt)
        ri[k] = math.sin(om[k] * hdt)
    return n


@njit(cache=True, inline="always")
def _phasor_step(i, t, n, amp, om, ph, zr, zi, rr, ri):
    """Sum of the sinusoids at half-step ``i`` (time ``t``): a direct evaluation every
    :data:`ANCHOR` half-steps, else the previous phasors rotated by one half-step."""
    acc = 0.0
    if i % ANCHOR == 0:
        for k in range(n):
            x = om[k] * t + ph[k]
            zr[k] = math.cos(x)
            zi[k] = math.sin(x)
            acc += amp[k] * zi[k]
    else:
        for k in range(n):
            a = zr[k]
            b = zi[k]
            zr[k] = a * rr[k] - b * ri[k]
            zi[k] = a * ri[k] + b * rr[k]
            acc += amp[k] * zi[k]
    return acc


@njit(cache=True, inline="always")
def _law_k(kind, y, plant, gains, kr, r, rd, rdd):
    """The controller ``kind`` (``KIND_FIXED_TIME``/``KIND_FINITE_TIME``) at state ``y`` with
    the reference values given and ``kr = K̂/Ĵ_m`` (``plant[4] / plant[5]``, computed once per
    run: the same number, one division less per evaluation): ``(τ, s, e1, e2, ż)``.

    The operations of :func:`closed_loop.closed_loop_rhs`'s law, in the same order (bit for
    bit the same values). With a literal ``kind`` (:func:`study_rk4`) the other law is not
    compiled into the stage: no branch, fewer live registers in the RK4 stage chain.
    """
    x1 = y[0]
    x3 = y[2]
    e1 = r - x3
    e2 = rd - y[3]
    phi = kr * (x3 - x1) + rdd
    if kind == KIND_FIXED_TIME:
        u, s = fixed_time_law(e1, e2, phi, gains[1], gains[2], gains[3], gains[4], gains[5],
                              gains[6], gains[7], gains[8])
        zd = 0.0
    else:
        u, s, zd = finite_time_law(e1, e2, y[4], phi, gains[1], gains[2], gains[3], gains[4],
                                   gains[5], gains[6], gains[7])
    return -plant[5] * u, s, e1, e2, zd


@njit(cache=True, inline="always")
def _rhs(kind, y, dy, plant, gains, kr, r, rd, rdd, d):
    """Closed-loop right-hand side (as :func:`closed_loop.closed_loop_rhs`, with the
    reference ``(r, ṙ, r̈)`` and the disturbance ``d`` given); returns ``(τ, e1)``."""
    tau, s, e1, e2, zd = _law_k(kind, y, plant, gains, kr, r, rd, rdd)
    x1 = y[0]
    spring = plant[0] * (y[2] - x1)
    dy[0] = y[1]
    dy[1] = (spring - plant[3] * math.sin(x1)) / plant[2]
    dy[2] = y[3]
    dy[3] = (tau + d - spring) / plant[1]
    dy[4] = zd
    return tau, e1


#: accumulator slots of :func:`_reduce`
_ACC = 12


@njit(cache=True, inline="always")
def _reduce(acc, t, E, tau, e1, j, t_f, tol):
    """Fold grid point ``j`` (time ``t``) into ``acc``: ``(E_max, E_min, peak |τ|, max |e1|,
    last j above tol, Σ|e1|, |e1_0|, |e1_j|, τ_{j}, Σ(Δτ)² after t_f, count, t_j)``."""
    if t >= t_f:
        if E > acc[0]:
            acc[0] = E
        if E < acc[1]:
            acc[1] = E
    a = abs(tau)
    if a > acc[2]:
        acc[2] = a
    ae = abs(e1)
    if ae > acc[3]:
        acc[3] = ae
    if ae >= tol:
        acc[4] = j
    acc[5] += ae
    if j == 0:
        acc[6] = ae
    elif acc[11] >= t_f:                       # the pair (j-1, j) starts in the window
        dtau = tau - acc[8]
        acc[9] += dtau * dtau
        acc[10] += 1.0
    acc[7] = ae
    acc[8] = tau
    acc[11] = t


@njit(cache=True, inline="always")  # tiny, once per run: no own specialisation
def _finish_common(acc, t0, t_last, n_out, out_m):
    """Residual, peak |τ|, max |e1|, IAE and chattering of a finished run (all but the
    convergence time)."""
    out_m[0] = 0.5 * (acc[0] - acc[1]) if acc[0] >= acc[1] else np.nan
    out_m[2] = acc[2]
    out_m[3] = acc[3]
    h = (t_last - t0) / n_out if n_out > 0 else 0.0
    out_m[4] = h * (acc[5] - 0.5 * (acc[6] + acc[7]))
    out_m[5] = math.sqrt(acc[9] / acc[10]) if acc[10] > 0.0 else np.nan


@njit(cache=True, inline="always")  # tiny, once per run: no own specialisation
def _nan_metrics(out_m):
    """The metrics of a failed run (status ≠ 0): all ``nan``."""
    for i in range(N_METRICS):
        out_m[i] = np.nan


@njit(cache=True, inline="always")  # tiny, once per run: no own specialisation
def _finish(acc, status, t0, dt_out, n_out, out_m, mult=1):
    """Metrics of a run on the grid ``t_j = t0 + dt_out·(j·mult)``, ``j = 0..n_out``."""
    if status != STATUS_OK:
        _nan_metrics(out_m)
        return
    _finish_common(acc, t0, t0 + dt_out * (n_out * mult), n_out, out_m)
    k = int(acc[4]) + 1
    out_m[1] = t0 + dt_out * (k * mult) if k <= n_out else np.nan


@njit(cache=True, inline="always")  # tiny, once per run: no own specialisation
def _acc_init(acc):
    acc[0] = -np.inf
    acc[1] = np.inf
    acc[2] = 0.0
    acc[3] = 0.0
    acc[4] = -1.0
    for i in range(5, _ACC):
        acc[i] = 0.0


@njit(cache=True, inline="always")
def _envelope_limits(y0, r0):
    """The envelope of a run starting at ``y0`` with the reference ``r0``: ``(π + |q0 −
    r0|, π + |q0 − θ0|)`` for :func:`_envelope`."""
    return ENVELOPE_RAD + abs(y0[0] - r0), ENVELOPE_RAD + abs(y0[0] - y0[2])


@njit(cache=True, inline="always")
def _envelope(y, r, lim_q, lim_d):
    """``(status, quantity)`` as :func:`closed_loop._check_state`: ``(STATUS_OK, -1)`` inside
    the envelope; ``STATUS_OUT_OF_BOUND`` with :data:`Q_LINK_ERROR` if ``|q − r| > lim_q``,
    with :data:`Q_DEFLECTION` if ``|q − θ| > lim_d`` (NaN: inside, as the driver's check)."""
    if abs(y[0] - r) > lim_q:
        return STATUS_OUT_OF_BOUND, Q_LINK_ERROR
    if abs(y[0] - y[2]) > lim_d:
        return STATUS_OUT_OF_BOUND, Q_DEFLECTION
    return STATUS_OK, -1


@njit(cache=True)
def study_rk4(kind, plant, refc, refs, gains, dist, step_time, y0, t0, dt, n_steps, t_f, tol,
              bound, out_m):
    """Classical RK4 (law at every stage) for ``n_steps`` steps of ``dt``; metrics on the
    step grid into ``out_m``. Returns ``(status, t_fail, quantity, n_rhs)`` as
    :func:`closed_loop.rk4_integrate` (same stage times, same divergence check).

    ``kind`` is the law of ``gains`` (``KIND_FIXED_TIME`` or ``KIND_FINITE_TIME``), a
    runtime value: one specialisation serves both laws (see :func:`_law_k`).
    """
    n = N_STATE
    y = np.empty(n)
    yt = np.empty(n)
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    acc = np.empty(_ACC)
    _acc_init(acc)
    for i in range(n):
        y[i] = y0[i]
    hdt = 0.5 * dt
    nmax = 1 + int(dist[8])
    amp = np.empty(nmax)
    om = np.empty(nmax)
    ph = np.empty(nmax)
    rr = np.empty(nmax)
    ri = np.empty(nmax)
    zr = np.empty(nmax)
    zi = np.empty(nmax)
    nc = _phasor_setup(dist, hdt, amp, om, ph, rr, ri)
    kr = plant[4] / plant[5]
    step = dist[0]
    t = t0
    r, rd, rdd = reference_eval(t, refc, refs)
    d = _phasor_step(0, t, nc, amp, om, ph, zr, zi, rr, ri) + (step if t >= step_time
                                                              else 0.0)
    n_rhs = 0
    status = STATUS_OK
    t_end = t0 + n_steps * dt
    q = -1
    lim_q, lim_d = _envelope_limits(y, r)
    for k in range(n_steps + 1):
        t = t0 + hdt * (2 * k)
        tau, e1 = _rhs(kind, y, k1, plant, gains, kr, r, rd, rdd, d)
        n_rhs += 1
        st, q = _check_state(y, tau, bound)
        if st == STATUS_OK:
            st, q = _envelope(y, r, lim_q, lim_d)
        if st != STATUS_OK:
            status = st
            t_end = t       # = t0 + k·dt exactly (hdt·2k: a power of 2 apart)
            break
        _reduce(acc, t0 + k * dt, y[0] - y[2], tau, e1, k, t_f, tol)
        if k == n_steps:
            break
        th = t0 + hdt * (2 * k + 1)
        rh, rdh, rddh = reference_eval(th, refc, refs)
        dh = _phasor_step(2 * k + 1, th, nc, amp, om, ph, zr, zi, rr, ri) + (
            step if th >= step_time else 0.0)
        for i in range(n):
            yt[i] = y[i] + hdt * k1[i]
        _rhs(kind, yt, k2, plant, gains, kr, rh, rdh, rddh, dh)
        for i in range(n):
            yt[i] = y[i] + hdt * k2[i]
        _rhs(kind, yt, k3, plant, gains, kr, rh, rdh, rddh, dh)
        t1 = t0 + hdt * (2 * k + 2)
        r, rd, rdd = reference_eval(t1, refc, refs)
        d = _phasor_step(2 * k + 2, t1, nc, amp, om, ph, zr, zi, rr, ri) + (
            step if t1 >= step_time else 0.0)
        for i in range(n):
            yt[i] = y[i] + dt * k3[i]
        _rhs(kind, yt, k4, plant, gains, kr, r, rd, rdd, d)
        n_rhs += 3
        for i in range(n):
            y[i] = y[i] + (dt / 6.0) * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
    _finish(acc, status, t0, dt, n_steps, out_m)
    return status, t_end, q, n_rhs


@njit(cache=True, parallel=True)
def study_rk4_batch(plants, refc, refs, gains, dists, step_times, y0s, t0, dt, n_steps, t_f,
                    tol, bound, out_m, status, t_fail, n_rhs):
    """:func:`study_rk4` for every run (row) in parallel; ``refc``, ``refs``, ``gains``
    are shared by all runs."""
    kind = KIND_FIXED_TIME if gains[0] == 0.0 else KIND_FINITE_TIME
    for r in prange(plants.shape[0]):
        st, tf_, qq, nr = study_rk4(kind, plants[r], refc, refs, gains, dists[r],
                                    step_times[r], y0s[r], t0, dt, n_steps, t_f, tol, bound,
                                    out_m[r])
        status[r] = st
        t_fail[r] = tf_
        n_rhs[r] = nr


@njit(cache=True)
def study_dop853(plant, refc, refs, gains, dist, step_time, y0, t0, t1, t_eval, breaks, rtol,
                 atol, max_steps, t_f, tol, bound, out_m, ys):
    """:func:`closed_loop.dop853_integrate` with the ``rms5`` norm (``simulate(solver="auto")``
    for the fixed-time law) on a study row (comb disturbance), metrics on ``t_eval``.

    The very integrator of ``simulate`` (same step loop, error norm, dense output), run with
    ``dkind=DIST_COMB``; the states at ``t_eval`` go to the work array ``ys``
    ``(t_eval.size, 5)`` and are then folded into ``out_m`` with the law at each of them
    (the values :func:`closed_loop.aux_eval` gives ``simulate``'s ``τ`` and ``e1``), the
    envelope checked at each (a run that left it is DIVERGED, whatever else stopped it
    later, as the driver's check). ``t_eval`` must be uniform (the IAE's ``h``).
    Convergence time is ``t_eval[k + 1]`` (``nan`` past the end). Returns ``(status,
    t_fail, quantity, n_rhs, n_accepted, n_rejected)``.
    """
    n_pts = t_eval.shape[0]
    for j in range(n_pts):
        ys[j, 0] = np.nan
    no_aux = np.empty((0, 4))
    st, tf_, qi, nr, na, nj = dop853_integrate(plant, refc, refs, gains, dist, step_time, y0,
                                               t0, t1, t_eval, breaks, rtol, atol, 0.0,
                                               np.inf, max_steps, bound, ys, no_aux,
                                               np.int64(DOP853_NORM_RMS5), np.int64(DIST_COMB))
    acc = np.empty(_ACC)
    _acc_init(acc)
    kr = plant[4] / plant[5]
    fixed = gains[0] == 0.0
    lim_q = 0.0
    lim_d = 0.0
    for j in range(n_pts):
        y = ys[j]
        if not math.isfinite(y[0]):         # not reached (the run stopped before)
            break
        te = t_eval[j]
        r, rd, rdd = reference_eval(te, refc, refs)
        if j == 0:
            lim_q, lim_d = _envelope_limits(y, r)
        se, qe = _envelope(y, r, lim_q, lim_d)
        if se != STATUS_OK:
            st = se
            tf_ = te
            qi = qe
            break
        if st != STATUS_OK:
            continue                        # only the envelope can still change the status
        if fixed:
            tau, s, e1, e2, zd = _law_k(KIND_FIXED_TIME, y, plant, gains, kr, r, rd, rdd)
        else:
            tau, s, e1, e2, zd = _law_k(KIND_FINITE_TIME, y, plant, gains, kr, r, rd, rdd)
        _reduce(acc, te, y[0] - y[2], tau, e1, j, t_f, tol)
    if st != STATUS_OK:
        _nan_metrics(out_m)
        return st, tf_, qi, nr, na, nj
    _finish_common(acc, t_eval[0], t_eval[n_pts - 1], n_pts - 1, out_m)
    k = int(acc[4]) + 1
    out_m[1] = t_eval[k] if k < n_pts else np.nan
    return st, tf_, qi, nr, na, nj


@njit(cache=True, parallel=True)
def study_dop853_batch(plants, refc, refs, gains, dists, step_times, y0s, t0, t1, t_eval,
                       breakss, n_breaks, rtol, atol, max_steps, t_f, tol, bound, out_m,
                       status, t_fail, n_rhs):
    """:func:`study_dop853` for every run in parallel (``breakss[r, :n_breaks[r]]``; one
    ``(t_eval.size, 5)`` work array per run, freed after it)."""
    n_pts = t_eval.shape[0]
    for r in prange(plants.shape[0]):
        ys = np.empty((n_pts, N_STATE))
        st, tf_, qq, nr, na, nj = study_dop853(
            plants[r], refc, refs, gains, dists[r], step_times[r], y0s[r], t0, t1, t_eval,
            breakss[r, : n_breaks[r]], rtol, atol, max_steps, t_f, tol, bound, out_m[r], ys)
        status[r] = st
        t_fail[r] = tf_
        n_rhs[r] = nr


@njit(cache=True)
def study_zoh(kind, plant, refc, refs, gains, dist, step_time, y0, t0, dt, substeps,
              n_samples, t_f, tol, bound, out_m):
    """The sampled (digital) controller of :func:`closed_loop.rk4_zoh_integrate` on a study
    row, metrics folded in at the sample instants ``t_k = t0 + dt·(k·substeps)``.

    At each ``t_k`` (``k = 0..n_samples``; the law is evaluated at ``t_N`` too) the law is
    evaluated once with the state at ``t_k``; ``τ_k`` and ``d(t_k)`` (:func:`comb_disturbance`)
    are held while ``substeps`` RK4 steps of ``dt`` integrate the plant, and the controller
    state advances by ``dt·ż(t_k)`` per substep. The state is checked (finite, ``|y| <=
    bound``) before every substep, as :func:`closed_loop.rk4_zoh_integrate`; the envelope at
    the samples. Returns ``(status, t_fail, quantity, n_rhs)``.
    """
    n = N_STATE
    y = np.empty(n)
    yt = np.empty(n)
    k1 = np.empty(4)
    k2 = np.empty(4)
    k3 = np.empty(4)
    k4 = np.empty(4)
    acc = np.empty(_ACC)
    _acc_init(acc)
    for i in range(n):
        y[i] = y0[i]
    kr = plant[4] / plant[5]
    n_rhs = 0
    status = STATUS_OK
    q = -1
    t_end = t0 + dt * (n_samples * substeps)
    lim_q = 0.0
    lim_d = 0.0
    for k in range(n_samples + 1):
        t = t0 + dt * (k * substeps)
        r, rd, rdd = reference_eval(t, refc, refs)
        tau, s, e1, e2, zd = _law_k(kind, y, plant, gains, kr, r, rd, rdd)
        n_rhs += 1
        st, q = _check_state(y, tau, bound)
        if st == STATUS_OK:
            if k == 0:
                lim_q, lim_d = _envelope_limits(y, r)
            st, q = _envelope(y, r, lim_q, lim_d)
        if st != STATUS_OK:
            status = st
            t_end = t
            break
        _reduce(acc, t, y[0] - y[2], tau, e1, k, t_f, tol)
        if k == n_samples:
            break
        d = comb_disturbance(t, dist, t >= step_time)
        for m in range(substeps):
            if m > 0:
                st, q = _check_state(y, tau, bound)
                if st != STATUS_OK:
                    status = st
                    t_end = t0 + dt * (k * substeps + m)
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
            y[4] = y[4] + dt * zd
        if status != STATUS_OK:
            break
    _finish(acc, status, t0, dt, n_samples, out_m, substeps)
    return status, t_end, q, n_rhs


@njit(cache=True, parallel=True)
def study_zoh_batch(plants, refc, refs, gains, dists, step_times, y0s, t0, ts, substeps,
                    n_samples, t_f, tol, bound, out_m, status, t_fail, n_rhs):
    """:func:`study_zoh` for every run (row) in parallel (``dt = ts/substeps``); ``refc``,
    ``refs``, ``gains`` are shared by all runs; the law's kind from ``gains[0]``."""
    kind = KIND_FIXED_TIME if gains[0] == 0.0 else KIND_FINITE_TIME
    dt = ts / substeps
    for r in prange(plants.shape[0]):
        st, tf_, qq, nr = study_zoh(kind, plants[r], refc, refs, gains, dists[r],
                                    step_times[r], y0s[r], t0, dt, substeps, n_samples, t_f,
                                    tol, bound, out_m[r])
        status[r] = st
        t_fail[r] = tf_
        n_rhs[r] = nr
