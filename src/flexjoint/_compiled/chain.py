"""Compiled (numba) rigid-body dynamics of a serial chain of 1-DoF joints (URDF fast path).

Featherstone's spatial-vector algorithms on a packed description of a pinocchio model
(:func:`pack_chain`): the recursive Newton-Euler algorithm (:func:`chain_rnea`, inverse
dynamics with gravity), the composite-rigid-body algorithm (:func:`chain_crba`, mass matrix)
and forward dynamics ``q̈ = M⁻¹(τ − rnea(q, q̇, 0))`` by Cholesky (:func:`chain_forward`).
Spatial vectors are ``[angular; linear]``; every body frame is its joint's frame, as in
pinocchio. Tested against pinocchio's ``rnea``/``crba``/``aba`` to rounding.

Packed chain (float64): ``[n, g_x, g_y, g_z]`` then per joint ``i`` (33 numbers):
``parent`` (−1 = base), ``type`` (0 revolute, 1 prismatic), ``S`` (6, motion subspace
``[ω; v]`` in the joint frame), ``R`` (9, row major) and ``p`` (3): the joint placement in
the parent frame, ``mass``, ``com`` (3), ``I_com`` (9, inertia about the centre of mass).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["pack_chain", "chain_rnea", "chain_crba", "chain_forward", "CHAIN_STRIDE"]

CHAIN_STRIDE = 33
_HEAD = 4


def pack_chain(links) -> np.ndarray:
    """Pack a :class:`flexjoint.models.links.URDFLinks` (its pinocchio model) for the kernels."""
    import pinocchio as pin

    from flexjoint.errors import InvalidParameterError

    model = links.model
    n = model.nv
    data = model.createData()
    pin.computeJointJacobians(model, data, np.zeros(model.nq))
    out = np.zeros(_HEAD + CHAIN_STRIDE * n)
    out[0] = n
    out[1:4] = np.asarray(model.gravity.linear)
    for i in range(1, model.njoints):
        k = _HEAD + CHAIN_STRIDE * (i - 1)
        col = model.joints[i].idx_v
        if col != i - 1 or model.joints[i].nv != 1:
            raise InvalidParameterError(
                "the compiled chain supports serial models of 1-DoF joints only")
        J = np.asarray(pin.getJointJacobian(model, data, i, pin.ReferenceFrame.LOCAL))[:, col]
        s = np.concatenate([J[3:], J[:3]])  # pinocchio [v; ω] -> [ω; v]
        if np.linalg.norm(s[:3]) > 0.5 and np.linalg.norm(s[3:]) < 1e-12:
            jtype = 0.0
        elif np.linalg.norm(s[:3]) < 1e-12:
            jtype = 1.0
        else:
            raise InvalidParameterError(f"joint {model.names[i]!r}: not a revolute or "
                                        "prismatic joint about its origin")
        place = model.jointPlacements[i]
        inert = model.inertias[i]
        out[k] = model.parents[i] - 1
        out[k + 1] = jtype
        out[k + 2:k + 8] = s
        out[k + 8:k + 17] = np.asarray(place.rotation).reshape(-1)
        out[k + 17:k + 20] = np.asarray(place.translation)
        out[k + 20] = inert.mass
        out[k + 21:k + 24] = np.asarray(inert.lever)
        out[k + 24:k + 33] = np.asarray(inert.inertia).reshape(-1)
    return out


@njit(cache=True, inline="always")
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True)
def _kinematics(chain, q, E, r):
    """Per joint: ``E[i]`` (child-from-parent rotation) and ``r[i]`` (child origin in parent)."""
    n = int(chain[0])
    Rj = np.empty((3, 3))
    for i in range(n):
        k = _HEAD + CHAIN_STRIDE * i
        R0 = chain[k + 8:k + 17].reshape((3, 3))
        if chain[k + 1] == 0.0:
            ax, ay, az = chain[k + 2], chain[k + 3], chain[k + 4]
            c = math.cos(q[i])
            s = math.sin(q[i])
            C = 1.0 - c
            Rj[0, 0] = c + ax * ax * C
            Rj[0, 1] = ax * ay * C - az * s
            Rj[0, 2] = ax * az * C + ay * s
            Rj[1, 0] = ay * ax * C + az * s
            Rj[1, 1] = c + ay * ay * C
            Rj[1, 2] = ay * az * C - ax * s
            Rj[2, 0] = az * ax * C - ay * s
            Rj[2, 1] = az * ay * C + ax * s
            Rj[2, 2] = c + az * az * C
            for a in range(3):
                r[i, a] = chain[k + 17 + a]
        else:
            for a in range(3):
                for b in range(3):
                    Rj[a, b] = 1.0 if a == b else 0.0
            for a in range(3):
                acc = chain[k + 17 + a]
                for b in range(3):
                    acc += R0[a, b] * chain[k + 5 + b] * q[i]
                r[i, a] = acc
        # E = (R0 Rj)^T
        for a in range(3):
            for b in range(3):
                acc = 0.0
                for m in range(3):
                    acc += R0[b, m] * Rj[m, a]
                E[i, a, b] = acc


@njit(cache=True, inline="always")
def _xmotion(E, r, i, v, out):
    """``out = X_i v`` (parent -> child motion transform)."""
    w0, w1, w2 = v[0], v[1], v[2]
    c0, c1, c2 = _cross(r[i, 0], r[i, 1], r[i, 2], w0, w1, w2)
    l0, l1, l2 = v[3] - c0, v[4] - c1, v[5] - c2
    for a in range(3):
        out[a] = E[i, a, 0] * w0 + E[i, a, 1] * w1 + E[i, a, 2] * w2
        out[3 + a] = E[i, a, 0] * l0 + E[i, a, 1] * l1 + E[i, a, 2] * l2


@njit(cache=True, inline="always")
def _xforce_t(E, r, i, f, out):
    """``out += X_iᵀ f`` (child -> parent force transform), accumulated."""
    n0 = E[i, 0, 0] * f[0] + E[i, 1, 0] * f[1] + E[i, 2, 0] * f[2]
    n1 = E[i, 0, 1] * f[0] + E[i, 1, 1] * f[1] + E[i, 2, 1] * f[2]
    n2 = E[i, 0, 2] * f[0] + E[i, 1, 2] * f[1] + E[i, 2, 2] * f[2]
    g0 = E[i, 0, 0] * f[3] + E[i, 1, 0] * f[4] + E[i, 2, 0] * f[5]
    g1 = E[i, 0, 1] * f[3] + E[i, 1, 1] * f[4] + E[i, 2, 1] * f[5]
    g2 = E[i, 0, 2] * f[3] + E[i, 1, 2] * f[4] + E[i, 2, 2] * f[5]
    c0, c1, c2 = _cross(r[i, 0], r[i, 1], r[i, 2], g0, g1, g2)
    out[0] += n0 + c0
    out[1] += n1 + c1
    out[2] += n2 + c2
    out[3] += g0
    out[4] += g1
    out[5] += g2


@njit(cache=True, inline="always")
def _inertia_times(chain, i, v, out):
    """``out = I_i v`` (spatial inertia at the joint origin)."""
    k = _HEAD + CHAIN_STRIDE * i
    m = chain[k + 20]
    cx, cy, cz = chain[k + 21], chain[k + 22], chain[k + 23]
    w0, w1, w2 = v[0], v[1], v[2]
    x0, x1, x2 = _cross(cx, cy, cz, w0, w1, w2)
    h0, h1, h2 = m * (v[3] - x0), m * (v[4] - x1), m * (v[5] - x2)
    L0, L1, L2 = _cross(cx, cy, cz, h0, h1, h2)
    Ic = chain[k + 24:k + 33]
    out[0] = Ic[0] * w0 + Ic[1] * w1 + Ic[2] * w2 + L0
    out[1] = Ic[3] * w0 + Ic[4] * w1 + Ic[5] * w2 + L1
    out[2] = Ic[6] * w0 + Ic[7] * w1 + Ic[8] * w2 + L2
    out[3] = h0
    out[4] = h1
    out[5] = h2


@njit(cache=True)
def chain_rnea(chain, q, v, a, with_gravity, tau):
    """Inverse dynamics ``τ = M(q) a + c(q, v) (+ g(q))`` into ``tau`` (recursive Newton-Euler)."""
    n = int(chain[0])
    E = np.empty((n, 3, 3))
    r = np.empty((n, 3))
    _kinematics(chain, q, E, r)
    vel = np.zeros((n, 6))
    acc = np.zeros((n, 6))
    frc = np.zeros((n, 6))
    tmp = np.empty(6)
    base = np.zeros(6)
    if with_gravity:
        base[3] = -chain[1]
        base[4] = -chain[2]
        base[5] = -chain[3]
    zero = np.zeros(6)
    for i in range(n):
        k = _HEAD + CHAIN_STRIDE * i
        p = int(chain[k])
        S = chain[k + 2:k + 8]
        if p < 0:
            _xmotion(E, r, i, zero, vel[i])
            _xmotion(E, r, i, base, acc[i])
        else:
            _xmotion(E, r, i, vel[p], vel[i])
            _xmotion(E, r, i, acc[p], acc[i])
        for m in range(6):
            vel[i, m] += S[m] * v[i]
            acc[i, m] += S[m] * a[i]
        # acc += v ×m (S q̇)
        vj0, vj1, vj2 = S[0] * v[i], S[1] * v[i], S[2] * v[i]
        vj3, vj4, vj5 = S[3] * v[i], S[4] * v[i], S[5] * v[i]
        w0, w1, w2 = vel[i, 0], vel[i, 1], vel[i, 2]
        u0, u1, u2 = vel[i, 3], vel[i, 4], vel[i, 5]
        c0, c1, c2 = _cross(w0, w1, w2, vj0, vj1, vj2)
        d0, d1, d2 = _cross(w0, w1, w2, vj3, vj4, vj5)
        e0, e1, e2 = _cross(u0, u1, u2, vj0, vj1, vj2)
        acc[i, 0] += c0
        acc[i, 1] += c1
        acc[i, 2] += c2
        acc[i, 3] += d0 + e0
        acc[i, 4] += d1 + e1
        acc[i, 5] += d2 + e2
        _inertia_times(chain, i, acc[i], frc[i])
        _inertia_times(chain, i, vel[i], tmp)
        # frc += v ×f (I v)
        c0, c1, c2 = _cross(w0, w1, w2, tmp[0], tmp[1], tmp[2])
        d0, d1, d2 = _cross(u0, u1, u2, tmp[3], tmp[4], tmp[5])
        e0, e1, e2 = _cross(w0, w1, w2, tmp[3], tmp[4], tmp[5])
        frc[i, 0] += c0 + d0
        frc[i, 1] += c1 + d1
        frc[i, 2] += c2 + d2
        frc[i, 3] += e0
        frc[i, 4] += e1
        frc[i, 5] += e2
    for i in range(n - 1, -1, -1):
        k = _HEAD + CHAIN_STRIDE * i
        S = chain[k + 2:k + 8]
        acc_t = 0.0
        for m in range(6):
            acc_t += S[m] * frc[i, m]
        tau[i] = acc_t
        p = int(chain[k])
        if p >= 0:
            _xforce_t(E, r, i, frc[i], frc[p])


@njit(cache=True)
def chain_crba(chain, q, M):
    """Joint-space mass matrix ``M(q)`` into ``M`` (composite rigid bodies, full symmetric)."""
    n = int(chain[0])
    E = np.empty((n, 3, 3))
    r = np.empty((n, 3))
    _kinematics(chain, q, E, r)
    # composite inertias as 6x6 matrices, built column by column from I_i e_m
    Ic = np.zeros((n, 6, 6))
    e = np.zeros(6)
    col = np.empty(6)
    for i in range(n):
        for m in range(6):
            e[:] = 0.0
            e[m] = 1.0
            _inertia_times(chain, i, e, col)
            for a in range(6):
                Ic[i, a, m] = col[a]
    X = np.zeros((6, 6))
    T = np.empty((6, 6))
    for i in range(n - 1, -1, -1):
        k = _HEAD + CHAIN_STRIDE * i
        p = int(chain[k])
        if p >= 0:
            # X = [[E, 0], [-E r̃, E]]
            for a in range(3):
                for b in range(3):
                    X[a, b] = E[i, a, b]
                    X[3 + a, 3 + b] = E[i, a, b]
                    X[a, 3 + b] = 0.0
            for a in range(3):
                # (E r̃)[a, :] = E[a, :] r̃
                ea0, ea1, ea2 = E[i, a, 0], E[i, a, 1], E[i, a, 2]
                rx, ry, rz = r[i, 0], r[i, 1], r[i, 2]
                X[3 + a, 0] = -(ea1 * rz - ea2 * ry)
                X[3 + a, 1] = -(ea2 * rx - ea0 * rz)
                X[3 + a, 2] = -(ea0 * ry - ea1 * rx)
            for a in range(6):
                for b in range(6):
                    acc = 0.0
                    for m in range(6):
                        acc += Ic[i, a, m] * X[m, b]
                    T[a, b] = acc
            for a in range(6):
                for b in range(6):
                    acc = 0.0
                    for m in range(6):
                        acc += X[m, a] * T[m, b]
                    Ic[p, a, b] += acc
    F = np.empty(6)
    G = np.zeros(6)
    for i in range(n):
        k = _HEAD + CHAIN_STRIDE * i
        S = chain[k + 2:k + 8]
        for a in range(6):
            acc = 0.0
            for m in range(6):
                acc += Ic[i, a, m] * S[m]
            F[a] = acc
        mii = 0.0
        for a in range(6):
            mii += S[a] * F[a]
        M[i, i] = mii
        j = i
        while True:
            kj = _HEAD + CHAIN_STRIDE * j
            p = int(chain[kj])
            if p < 0:
                break
            G[:] = 0.0
            _xforce_t(E, r, j, F, G)
            for a in range(6):
                F[a] = G[a]
            j = p
            kp = _HEAD + CHAIN_STRIDE * j
            mij = 0.0
            for a in range(6):
                mij += chain[kp + 2 + a] * F[a]
            M[i, j] = mij
            M[j, i] = mij


@njit(cache=True)
def chain_forward(chain, q, v, tau, qdd):
    """Forward dynamics ``q̈ = M⁻¹(τ − c − g)`` into ``qdd`` (Cholesky of the CRBA matrix)."""
    n = int(chain[0])
    M = np.empty((n, n))
    chain_crba(chain, q, M)
    b = np.empty(n)
    zero = np.zeros(n)
    chain_rnea(chain, q, v, zero, True, b)
    for i in range(n):
        b[i] = tau[i] - b[i]
    # Cholesky M = L Lᵀ in place (lower)
    for j in range(n):
        s = M[j, j]
        for m in range(j):
            s -= M[j, m] * M[j, m]
        d = math.sqrt(s)
        M[j, j] = d
        for i in range(j + 1, n):
            s = M[i, j]
            for m in range(j):
                s -= M[i, m] * M[j, m]
            M[i, j] = s / d
    for i in range(n):
        s = b[i]
        for m in range(i):
            s -= M[i, m] * qdd[m]
        qdd[i] = s / M[i, i]
    for i in range(n - 1, -1, -1):
        s = qdd[i]
        for m in range(i + 1, n):
            s -= M[m, i] * qdd[m]
        qdd[i] = s / M[i, i]
