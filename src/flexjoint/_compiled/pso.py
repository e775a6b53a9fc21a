"""Compiled (numba) global-best PSO on the closed-form HOTP residual (section 3.2, eq. 57).

The same swarm update, in the same order, as :func:`flexjoint.optimize.pso.pso` (tested equal
to 1e-12), with the closed-form residual of :mod:`flexjoint.analysis.vibration` evaluated
per particle in compiled code.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["hotp_residual_tables", "hotp_residual_scalar", "pso_hotp", "pso_hotp_compiled"]

# ---------------------------------------------------------------------------------------
# compiled global-best PSO on the closed-form HOTP residual (section 3.2, eq. 57)
# ---------------------------------------------------------------------------------------
_SMALL_BETA = 2.0
_N_SERIES = 40


def hotp_residual_tables() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Constant tables of the HOTP residual ``A(ε6, β) = |F0(β) + ε6 F1(β)|``.

    ``F_r(β) = ∫₀¹ q_r(τ) e^{−iβτ} dτ`` with ``q_0`` = derivative of the quintic
    ``10τ³ − 15τ⁴ + 6τ⁵`` and ``q_1`` = derivative of ``−τ³ + 3τ⁴ − 3τ⁵ + τ⁶`` (the ε6
    direction of eq. 47). Returns ``(v0, v1, ser)``: derivatives ``q_r^{(j)}(0)``,
    ``q_r^{(j)}(1)`` (shape (2, 6)) for the exact by-parts sum used for ``β >= 2``, and the
    power-series coefficients ``Σ_n q_{r,n}/(n+k+1)`` (shape (2, 40)) used for ``β < 2``.
    """
    p = np.array([[0, 0, 0, 10.0, -15.0, 6.0, 0.0], [0, 0, 0, -1.0, 3.0, -3.0, 1.0]])
    q = np.stack([np.polynomial.polynomial.polyder(r) for r in p])       # (2, 6)
    m = q.shape[1]
    v0 = np.zeros((2, m))
    v1 = np.zeros((2, m))
    for r in range(2):
        d = q[r]
        for j in range(m):
            v0[r, j] = np.polynomial.polynomial.polyval(0.0, d) if d.size else 0.0
            v1[r, j] = np.polynomial.polynomial.polyval(1.0, d) if d.size else 0.0
            d = np.polynomial.polynomial.polyder(d) if d.size > 1 else np.zeros(1)
    ser = np.zeros((2, _N_SERIES))
    n = np.arange(m)
    for k in range(_N_SERIES):
        ser[:, k] = (q / (n + k + 1.0)).sum(axis=1)
    return v0, v1, ser


@njit(cache=True)
def hotp_residual_scalar(eps6, beta, v0, v1, ser):
    """Normalised residual amplitude ``|F0(β) + ε6 F1(β)|`` (corrected eq. 45), ``β = ω t_f``.

    Exact: by-parts sum ``Σ_j (q^{(j)}(0) − q^{(j)}(1) e^{−iβ}) / (iβ)^{j+1}`` for ``β >= 2``,
    the everywhere-convergent power series (40 terms) for ``β < 2``; the same representations
    as :func:`flexjoint.analysis.vibration.hotp_residual` (equal to rounding, tested).
    """
    f0 = 0.0 + 0.0j
    f1 = 0.0 + 0.0j
    if abs(beta) < _SMALL_BETA:
        z = -1j * beta
        zk = 1.0 + 0.0j
        for k in range(ser.shape[1]):
            f0 += zk * ser[0, k]
            f1 += zk * ser[1, k]
            zk = zk * z / (k + 1)
    else:
        inv = 1.0 / (1j * beta)
        e = complex(math.cos(beta), -math.sin(beta))
        p = inv
        for j in range(v0.shape[1]):
            f0 += p * (v0[0, j] - v1[0, j] * e)
            f1 += p * (v0[1, j] - v1[1, j] * e)
            p = p * inv
    return abs(f0 + eps6 * f1)


@njit(cache=True)
def _hotp_swarm_cost(x, omega, v0, v1, ser, out):
    """Residual of every particle into ``out``; returns the number of NaN values."""
    n_nan = 0
    for i in range(x.shape[0]):
        out[i] = hotp_residual_scalar(x[i, 0], omega * x[i, 1], v0, v1, ser)
        if out[i] != out[i]:
            n_nan += 1
    return n_nan


@njit(cache=True)
def pso_hotp(gen, lo, hi, n, weights, c1, c2, v_max_fraction, omega, v0, v1, ser, history,
             ghist):
    """Global-best PSO of ``(ε6, t_f)`` on the closed-form residual, compiled.

    Step for step the algorithm of :func:`flexjoint.optimize.pso.pso` (same random stream
    drawn from ``gen``, same update order: ``v = w v + c1 r1 (p − x) + c2 r2 (g − x)``,
    velocity clamp ``±v_max_fraction·span``, absorbing walls that zero the velocity), with
    the objective evaluated in the loop. ``weights`` holds the inertia of each iteration.
    Fills ``history`` (iters+1,) and ``ghist`` (iters+1, 2); returns ``(gbest, gcost,
    n_nan)``, ``n_nan`` = number of NaN residuals met (the caller must reject the run if > 0:
    the numpy PSO raises at the first one).
    """
    d = 2
    iters = weights.shape[0]
    span = hi - lo
    vmax = v_max_fraction * span
    x = lo + span * gen.random((n, d))
    v = vmax * (2.0 * gen.random((n, d)) - 1.0)
    f = np.empty(n)
    n_nan = _hotp_swarm_cost(x, omega, v0, v1, ser, f)
    pbest = x.copy()
    pcost = f.copy()
    g = int(np.argmin(pcost))
    gbest = pbest[g].copy()
    gcost = pcost[g]
    history[0] = gcost
    ghist[0, 0] = gbest[0]
    ghist[0, 1] = gbest[1]
    for k in range(iters):
        r = gen.random((2, n, d))
        w = weights[k]
        for i in range(n):
            for j in range(d):
                vv = v[i, j] * w
                vv = vv + (pbest[i, j] - x[i, j]) * r[0, i, j] * c1
                vv = vv + (gbest[j] - x[i, j]) * r[1, i, j] * c2
                vv = min(vv, vmax[j])
                vv = max(vv, -vmax[j])
                xx = x[i, j] + vv
                if xx < lo[j] or xx > hi[j]:
                    xx = max(min(xx, hi[j]), lo[j])
                    vv = 0.0
                x[i, j] = xx
                v[i, j] = vv
        n_nan += _hotp_swarm_cost(x, omega, v0, v1, ser, f)
        improved = False
        for i in range(n):
            if f[i] < pcost[i]:
                pcost[i] = f[i]
                pbest[i, 0] = x[i, 0]
                pbest[i, 1] = x[i, 1]
                improved = True
        if improved:
            g = int(np.argmin(pcost))
            if pcost[g] < gcost:
                gcost = pcost[g]
                gbest[0] = pbest[g, 0]
                gbest[1] = pbest[g, 1]
        history[k + 1] = gcost
        ghist[k + 1, 0] = gbest[0]
        ghist[k + 1, 1] = gbest[1]
    return gbest, gcost, n_nan


_HOTP_TABLES: tuple | None = None


def pso_hotp_compiled(gen: np.random.Generator, omega: float, *, eps6_bounds=(0.0, 1.0),
                      tf_bounds=(0.01, 5.0), n_particles: int = 50, iterations: int = 100,
                      w_start: float = 0.8, w_end: float = 0.4, c1: float = 2.0,
                      c2: float = 2.0, v_max_fraction: float = 0.2) -> dict:
    """Run :func:`pso_hotp` (arguments already validated by the caller, e.g. ``optimize_hotp``).

    ``omega`` = √(K/J_l) [rad/s]; ``tf_bounds`` [s] with LO > 0. Inertia linear from
    ``w_start`` to ``w_end`` over the iterations (``numpy.linspace``, as ``pso``). Returns
    ``{"eps6", "t_f", "residual_normalized", "history", "best_position_history",
    "n_evaluations", "n_nan"}``.
    """
    global _HOTP_TABLES
    if _HOTP_TABLES is None:
        _HOTP_TABLES = hotp_residual_tables()
    v0, v1, ser = _HOTP_TABLES
    lo = np.array([eps6_bounds[0], tf_bounds[0]], dtype=float)
    hi = np.array([eps6_bounds[1], tf_bounds[1]], dtype=float)
    iters = int(iterations)
    weights = np.linspace(w_start, w_end, iters) if iters > 1 else np.array([float(w_start)])
    history = np.empty(iters + 1)
    ghist = np.empty((iters + 1, 2))
    gbest, gcost, n_nan = pso_hotp(gen, lo, hi, int(n_particles), weights, float(c1), float(c2),
                            float(v_max_fraction), float(omega), v0, v1, ser, history, ghist)
    return {"eps6": float(gbest[0]), "t_f": float(gbest[1]),
            "residual_normalized": float(gcost), "history": history,
            "best_position_history": ghist,
            "n_evaluations": int(n_particles) * (iters + 1), "n_nan": int(n_nan)}
