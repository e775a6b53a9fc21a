"""Single-link flexible-joint manipulator dynamics (paper eqs. 1-2).

State ``x = (eta, eta_dot, theta, theta_dot)``: link angle η, link rate, motor
angle ϑ, motor rate [rad, rad/s]. Vectorised over any leading batch axes.
"""

from __future__ import annotations

import numpy as np

from flexjoint.models.params import JointParams

__all__ = ["dynamics", "link_acceleration", "motor_acceleration", "equilibrium_motor_angle"]


def link_acceleration(eta, theta, K, J_l, Mgl):
    """η̈ = (K/J_l)(ϑ − η) − (Mgl/J_l) sin η (eq. 2, second line)."""
    return (K * (theta - eta) - Mgl * np.sin(eta)) / J_l


def motor_acceleration(eta, theta, tau, d, K, J_m):
    """ϑ̈ = τ_m/J_m + d/J_m − (K/J_m)(ϑ − η) (eq. 2, fourth line)."""
    return (tau + d - K * (theta - eta)) / J_m


def dynamics(t, x, tau, params: JointParams, d=0.0):
    """Right-hand side ``dx/dt`` of eq. 2.

    Parameters
    ----------
    t : float
        Time [s] (unused: the plant is time invariant; kept for a uniform signature).
    x : array_like, shape (..., 4)
        State (η, η̇, ϑ, ϑ̇) [rad, rad/s].
    tau : array_like, broadcastable to ``x[..., 0]``
        Motor torque τ_m [N·m].
    params : JointParams
        Physical parameters.
    d : array_like, optional
        Disturbance torque on the motor side [N·m] (eq. 2).

    Returns
    -------
    ndarray, shape (..., 4)
    """
    x = np.asarray(x, dtype=float)
    eta, eta_d, theta, theta_d = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
    out = np.empty(np.broadcast_shapes(x.shape, np.shape(tau) + (4,), np.shape(d) + (4,)))
    out[..., 0] = eta_d
    out[..., 1] = link_acceleration(eta, theta, params.K, params.J_l, params.Mgl)
    out[..., 2] = theta_d
    out[..., 3] = motor_acceleration(eta, theta, tau, d, params.K, params.J_m)
    return out


def equilibrium_motor_angle(eta, params: JointParams):
    """Motor angle that holds the link at rest at ``eta``: ϑ = η + (Mgl/K) sin η (eq. 18)."""
    return np.asarray(eta) + params.Mgl / params.K * np.sin(eta)
