"""Exact ``∫₀¹ q(τ) e^{−iβτ} dτ`` for polynomials ``q`` (foundation layer).

Used by the trajectory models (``PolynomialTrajectory._residual_transform``) and by the
residual-vibration analysis (:mod:`flexjoint.analysis.vibration`, which re-exports
:func:`poly_exp_integral`). Lives in the foundation layer so that models need not import
the analysis layer.

Two exact representations are used, chosen per element so that no catastrophic
cancellation occurs:

* ``|β| >= 2``: repeated integration by parts, a *finite* sum
  ``−Σ_j [q^{(j)}(1) e^{−iβ} − q^{(j)}(0)] / (iβ)^{j+1}`` (j = 0..deg q);
* ``|β| < 2``: the everywhere-convergent power series
  ``Σ_k (−iβ)^k/k! · Σ_n q_n/(n+k+1)`` truncated after 40 terms
  (remainder < 2⁴⁰/40! ≈ 1e-36 relative to the coefficient scale).

Both are evaluated with a few whole-array operations (no Python loop over the
coefficients or series terms), so the function is cheap enough to be a swarm objective.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

__all__ = ["poly_exp_integral", "PolyExpBasis"]

_SMALL_BETA = 2.0
_N_SERIES = 40  # terms of the power series: 2**40/40! ~ 1e-36


@lru_cache(maxsize=32)
def _series_matrix(m: int) -> np.ndarray:
    """``H[n, k] = 1 / (n + k + 1) · 1/k!``, shape (m, _N_SERIES)."""
    n = np.arange(m)[:, None]
    k = np.arange(_N_SERIES)[None, :]
    fact = np.array([math.factorial(int(j)) for j in range(_N_SERIES)], dtype=float)
    h = 1.0 / (n + k + 1.0) / fact[None, :]
    h.setflags(write=False)
    return h


@lru_cache(maxsize=32)
def _derivative_matrices(m: int) -> tuple[np.ndarray, np.ndarray]:
    """``P1[n, j] = n!/(n−j)!`` (value of the j-th derivative of τⁿ at 1), ``P0 = diag(j!)``."""
    p1 = np.zeros((m, m))
    for n in range(m):
        for j in range(n + 1):
            p1[n, j] = math.perm(n, j)
    p0 = np.diag([float(math.factorial(j)) for j in range(m)])
    p1.setflags(write=False)
    p0.setflags(write=False)
    return p1, p0


def poly_exp_integral(q, beta):
    """``∫₀¹ q(τ) e^{−iβτ} dτ`` for a polynomial ``q`` (ascending coefficients, last axis).

    Parameters
    ----------
    q : array_like, shape (..., m+1)
        Ascending coefficients of ``q`` along the last axis.
    beta : array_like
        Dimensionless frequency ``β`` (for the residual vibration ``β = ω t_f``);
        broadcasts against ``q.shape[:-1]``.

    Returns
    -------
    ndarray of complex, shape ``broadcast(q.shape[:-1], beta.shape)``
        Exact up to rounding (see the module docstring).
    """
    q = np.asarray(q, dtype=float)
    beta = np.asarray(beta, dtype=float)
    shape = np.broadcast_shapes(q.shape[:-1], beta.shape)
    m = q.shape[-1]
    qb = np.broadcast_to(q, shape + (m,))
    bb = np.broadcast_to(beta, shape)
    out = np.empty(shape, dtype=complex)
    small = np.abs(bb) < _SMALL_BETA
    n_small = int(np.count_nonzero(small))
    if n_small:
        b = bb[small]
        coef = qb[small] @ _series_matrix(m)  # (N, K): Σ_n q_n / ((n+k+1) k!)
        zk = np.empty((b.size, _N_SERIES), dtype=complex)
        zk[:, 0] = 1.0
        zk[:, 1:] = (-1j * b)[:, None]
        np.cumprod(zk, axis=1, out=zk)
        out[small] = np.einsum("ik,ik->i", coef, zk)
    if n_small < small.size:
        big = ~small
        b = bb[big]
        qq = qb[big]
        p1, p0 = _derivative_matrices(m)
        v1 = qq @ p1  # q^{(j)}(1)
        v0 = qq @ p0  # q^{(j)}(0)
        e = np.exp(-1j * b)
        inv = np.empty((b.size, m), dtype=complex)
        inv[:] = (1.0 / (1j * b))[:, None]
        np.cumprod(inv, axis=1, out=inv)  # 1/(iβ)^{j+1}
        out[big] = -np.einsum("ij,ij->i", v1 * e[:, None] - v0, inv)
    return out


class PolyExpBasis:
    """Fast ``∫₀¹ q_r(τ) e^{−iβτ} dτ`` for a *fixed* set of polynomials ``q_r`` (rows).

    Same exact representations as :func:`poly_exp_integral`, with everything that does not
    depend on ``β`` precomputed, so that one call for many ``β`` is a few small matrix
    products (used for the swarm objective of the HOTP).

    Parameters
    ----------
    basis : array_like, shape (r, m)
        Ascending coefficients of the ``r`` polynomials.
    """

    def __init__(self, basis):
        q = np.atleast_2d(np.asarray(basis, dtype=float))
        m = q.shape[-1]
        p1, p0 = _derivative_matrices(m)
        self._series = np.ascontiguousarray((q @ _series_matrix(m)).T)  # (K, r)
        self._v1 = np.ascontiguousarray((q @ p1).T)  # (m, r)
        self._v0 = np.ascontiguousarray((q @ p0).T)
        self._m = m
        self.n_basis = q.shape[0]

    def __call__(self, beta) -> np.ndarray:
        """Complex array of shape ``(*np.shape(beta), r)``.

        ``beta`` may be complex (``β = −iλh`` of a damped exponential ``e^{λτh}``): both
        representations are analytic in ``β``.
        """
        beta = np.asarray(beta)
        beta = beta.astype(complex if np.iscomplexobj(beta) else float, copy=False)
        shape = beta.shape
        b = beta.ravel()
        small = np.abs(b) < _SMALL_BETA
        any_small = bool(small.any())
        all_small = any_small and bool(small.all())
        out = None
        if not all_small:
            # by-parts sum; small entries are evaluated at a harmless β and replaced below
            bb = np.where(small, _SMALL_BETA, b) if any_small else b
            inv = np.empty((bb.size, self._m), dtype=complex)
            inv[:] = (1.0 / (1j * bb))[:, None]
            np.cumprod(inv, axis=1, out=inv)
            out = inv @ self._v0 - np.exp(-1j * bb)[:, None] * (inv @ self._v1)
        if any_small:
            bs = np.where(small, b, 0.0) if not all_small else b
            zk = np.empty((bs.size, _N_SERIES), dtype=complex)
            zk[:, 0] = 1.0
            zk[:, 1:] = (-1j * bs)[:, None]
            np.cumprod(zk, axis=1, out=zk)
            series = zk @ self._series
            out = series if out is None else np.where(small[:, None], series, out)
        return out.reshape(shape + (self.n_basis,))
