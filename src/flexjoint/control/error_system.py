"""The motor-side error system of every joint (eqs. 3-5), computed in one place.

For each joint ``i`` with motor reference ``r_i`` (and its derivatives ``ṙ_i, r̈_i``):

* ``e1 = r − θ`` (motor tracking error, eq. 3), ``e2 = ė1 = ṙ − θ̇``;
* ``φ = r̈ + B⁻¹[K(θ − q) + D(θ̇ − q̇) + F_m θ̇]`` (eq. 5; single joint: ``(K/J_m)(ϑ − η) + r̈``),
  taken from the controller's *model* (:meth:`flexjoint.models.plant.Plant.motor_drift`);
* ``ė2 = φ + u − B⁻¹ d`` with the control input ``u = −B⁻¹ τ`` (``τ = −B u``).

Every controller receives ``(e1, e2, φ)`` from :func:`error_system` and returns ``u``.
"""

from __future__ import annotations

__all__ = ["error_system", "torque_from_input"]


def error_system(model, x, ref):
    """``(e1, e2, φ)`` per joint.

    Parameters
    ----------
    model : Plant
        The controller's model (``motor_drift``; ``n_joints`` = n).
    x : ndarray (..., 4n)
        Plant state (q, q̇, θ, θ̇) [rad, rad/s].
    ref : ndarray (3, ..., n)
        Motor reference ``θ_ref, θ̇_ref, θ̈_ref`` [rad, rad/s, rad/s²].

    Returns
    -------
    e1, e2, phi : ndarray (..., n)
        [rad], [rad/s], [rad/s²].
    """
    n = model.n_joints
    e1 = ref[0] - x[..., 2 * n:3 * n]
    e2 = ref[1] - x[..., 3 * n:4 * n]
    phi = model.motor_drift(x) + ref[2]
    return e1, e2, phi


def torque_from_input(model, u):
    """Motor torque ``τ = −B u`` [N·m] for control input ``u`` (..., n) [rad/s²]."""
    _K, B = model.motor_model()
    return -B * u
