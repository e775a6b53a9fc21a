"""Residual vibration of the link after a rest-to-rest motor plan (paper section 3.1).

Definition
----------
With the gravity term of eq. 18 the link obeys eq. 17, ``η̈ = ω²(ϑ̃ − η)`` with
``ω = √(K/J_l)``. For a motor plan ``ϑ̃(t) = η0 + Δ·p(t/t_f)`` (``Δ = ηf − η0``)
and the link at rest at ``η0`` at ``t = 0``, the link oscillates about ``ηf``
after ``t_f`` with amplitude ``|Δ|·A``, where the *normalised* amplitude is

    A(β) = | ∫₀¹ p'(τ) e^{−iβτ} dτ |,     β = ω t_f.                     (*)

Proof sketch (Duhamel): ``η − ϑ̃ = −∫₀ᵗ cos ω(t−s) ϑ̃'(s) ds`` and
``η̇/ω = ∫₀ᵗ sin ω(t−s) ϑ̃'(s) ds``; for ``t ≥ t_f`` both are the real and
imaginary parts of ``e^{iωt}`` times the fixed complex number (*).
This replaces the garbled eqs. 39-45 (see docs/paper-errata.md).

The integral of a polynomial times ``e^{−iβτ}`` is computed exactly: by
repeated integration by parts for ``|β| >= 2`` (finite sum) and by its
everywhere-convergent power series for ``|β| < 2`` (no cancellation).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "poly_exp_integral",
    "residual_transform",
    "residual_amplitude_coefficients",
    "hotp_residual",
    "cubic_residual",
]

_SMALL_BETA = 2.0
_N_SERIES = 40  # terms of the power series: 2**40/40! ~ 1e-36


def _poly_derivative(c: np.ndarray) -> np.ndarray:
    """Ascending coefficients of the derivative along the last axis."""
    n = c.shape[-1]
    if n <= 1:
        return np.zeros(c.shape[:-1] + (1,), dtype=c.dtype)
    return c[..., 1:] * np.arange(1, n, dtype=float)


def poly_exp_integral(q, beta):
    """``∫₀¹ q(τ) e^{−iβτ} dτ`` for a polynomial ``q`` (ascending coefficients, last axis).

    Vectorised: ``q`` has shape ``(..., m+1)``, ``beta`` broadcasts against ``q.shape[:-1]``.
    Returns a complex array of the broadcast shape. Exact up to rounding.
    """
    q = np.asarray(q, dtype=float)
    beta = np.asarray(beta, dtype=float)
    shape = np.broadcast_shapes(q.shape[:-1], beta.shape)
    q = np.broadcast_to(q, shape + q.shape[-1:])
    beta = np.broadcast_to(beta, shape)
    out = np.empty(shape, dtype=complex)
    small = np.abs(beta) < _SMALL_BETA
    m = q.shape[-1]
    if np.any(small):
        # Σ_n q_n Σ_k (−iβ)^k / (k! (n+k+1))
        b = beta[small]
        qs = q[small]
        acc = np.zeros(b.shape, dtype=complex)
        z = -1j * b
        zk = np.ones_like(z)
        for k in range(_N_SERIES):
            inner = np.zeros(b.shape)
            for n in range(m):
                inner = inner + qs[..., n] / (n + k + 1)
            acc = acc + zk * inner
            zk = zk * z / (k + 1)
        out[small] = acc
    big = ~small
    if np.any(big):
        # −Σ_j [q^{(j)}(1) e^{−iβ} − q^{(j)}(0)] / (iβ)^{j+1}
        b = beta[big]
        d = q[big]
        e = np.exp(-1j * b)
        ib = 1j * b
        acc = np.zeros(b.shape, dtype=complex)
        denom = ib.copy()
        for _ in range(m):
            acc = acc - (d.sum(axis=-1) * e - d[..., 0]) / denom
            d = _poly_derivative(d)
            denom = denom * ib
        out[big] = acc
    return out


def residual_transform(coefficients, beta):
    """Complex residual ``F(β) = ∫₀¹ p'(τ) e^{−iβτ} dτ`` of a normalised plan ``p``.

    ``|F|`` is the normalised residual amplitude; ``F`` is linear in the coefficients.
    """
    c = np.asarray(coefficients, dtype=float)
    return poly_exp_integral(_poly_derivative(c), beta)


def residual_amplitude_coefficients(coefficients, omega, t_f):
    """Normalised residual amplitude ``A`` (per unit move) of a polynomial plan.

    Parameters
    ----------
    coefficients : array_like, shape (..., n+1)
        Ascending coefficients of the normalised plan ``p`` (p(0)=0, p(1)=1).
    omega : float or array_like
        Joint frequency ω = √(K/J_l) [rad/s].
    t_f : float or array_like
        Plan duration [s].
    """
    beta = np.asarray(omega, dtype=float) * np.asarray(t_f, dtype=float)
    return np.abs(residual_transform(coefficients, beta))


# HOTP coefficients are affine in ε6: p = p_quintic + ε6 · (τ³·(−1) + 3τ⁴ − 3τ⁵ + τ⁶)
_Q_QUINTIC = np.array([0.0, 0.0, 0.0, 10.0, -15.0, 6.0, 0.0])
_Q_EPS6 = np.array([0.0, 0.0, 0.0, -1.0, 3.0, -3.0, 1.0])


def hotp_residual(eps6, t_f, omega):
    """Normalised residual amplitude of the HOTP (eq. 47) for arrays of (ε6, t_f) (broadcast).

    ``omega`` is ω = √(K/J_l) [rad/s]; ``t_f`` in s. Implements the corrected eq. 45.
    """
    eps6 = np.asarray(eps6, dtype=float)
    beta = np.asarray(omega, dtype=float) * np.asarray(t_f, dtype=float)
    f0 = residual_transform(_Q_QUINTIC, beta)
    f1 = residual_transform(_Q_EPS6, beta)
    return np.abs(f0 + eps6 * f1)


def cubic_residual(t_f, omega):
    """Normalised residual amplitude of the rest-to-rest cubic 3τ² − 2τ³ (vectorised over t_f)."""
    from .trajectories.polynomial import CUBIC_COEFFICIENTS

    beta = np.asarray(omega, dtype=float) * np.asarray(t_f, dtype=float)
    return np.abs(residual_transform(CUBIC_COEFFICIENTS, beta))


def _check_math() -> None:  # pragma: no cover - developer sanity aid
    assert math.isclose(abs(complex(poly_exp_integral([1.0], 0.0))), 1.0)
