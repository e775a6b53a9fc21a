"""Modal analysis of an elastic-joint arm at a pose (motors held at rest).

With the motors clamped at the static motor angles ``θ_s = q + K⁻¹ g(q)`` (eq. 18
generalised), small link motions ``δq`` about the static equilibrium ``q`` obey

    M(q) δq̈ + (K + ∂g/∂q(q)) δq = 0

(the Coriolis vector is quadratic in q̇ and drops out; damping is ignored for the
frequencies). The held-motor modes are the generalised eigenpairs
``(K + G) φ = ω² M φ`` with ``G = ∂g/∂q`` symmetric; frequencies ``f = ω / 2π`` [Hz],
sorted ascending; mode shapes are ``M``-orthonormal (``φᵀ M φ = I``).

For one link (``M = J_l``, ``g = Mgl sin q``): ``f = √((K + Mgl cos q)/J_l)/(2π)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexjoint.errors import InvalidParameterError

__all__ = ["HeldMotorModes", "held_motor_modes"]


@dataclass(frozen=True)
class HeldMotorModes:
    """Held-motor link modes at one pose.

    Attributes
    ----------
    q : ndarray, shape (n,)
        Link pose [rad].
    omega_squared : ndarray, shape (n,)
        Eigenvalues ``ω²`` [rad²/s²], ascending (negative: statically unstable direction).
    frequencies_hz : ndarray, shape (n,)
        ``√ω² / 2π`` [Hz] for the stable modes, NaN where ``ω² <= 0``.
    shapes : ndarray, shape (n, n)
        Column ``k`` is the mode shape of ``frequencies_hz[k]`` (M-orthonormal).
    stable : bool
        All ``ω² > 0`` (the pose is a stable equilibrium with the motors held).

    Examples
    --------
    >>> import numpy as np
    >>> import flexjoint as fj
    >>> arm = fj.ElasticJointArm.from_robot("planar2")
    >>> modes = fj.held_motor_modes(arm, np.radians([60, -30]))
    >>> modes.stable, modes.frequencies_hz.round(2).tolist(), modes.shapes.shape   # [Hz]
    (True, [2.61, 10.99], (2, 2))
    """

    q: np.ndarray
    omega_squared: np.ndarray
    frequencies_hz: np.ndarray
    shapes: np.ndarray
    stable: bool

    def to_dict(self) -> dict:
        """Plain-data form (JSON friendly; keys carry their units).

        Returns
        -------
        dict
            ``q_rad``, ``mode_frequencies_hz`` (``None`` for a non-finite one),
            ``mode_shapes`` (rows as lists) and ``stable``, among others.

        Examples
        --------
        >>> import numpy as np
        >>> import flexjoint as fj
        >>> arm = fj.ElasticJointArm.from_robot("planar2")
        >>> d = fj.held_motor_modes(arm, np.radians([60, -30])).to_dict()
        >>> [round(f, 2) for f in d["mode_frequencies_hz"]], d["stable"]   # [Hz]
        ([2.61, 10.99], True)
        """
        return {
            "q_rad": [float(v) for v in self.q],
            "mode_frequencies_hz": [None if not np.isfinite(f) else float(f)
                                    for f in self.frequencies_hz],
            "mode_shapes": [[float(v) for v in row] for row in self.shapes],
            "stable": bool(self.stable),
        }


def held_motor_modes(arm, q) -> HeldMotorModes:
    """Held-motor link modes of ``arm`` (an ``ElasticJointArm``) at the pose ``q``.

    Parameters
    ----------
    arm : ElasticJointArm
        The plant (its links must provide ``gravity_jacobian``).
    q : array_like, shape (n,)
        Link pose [rad].

    Returns
    -------
    HeldMotorModes
        ``omega_squared`` [rad²/s²], ``frequencies_hz``, mode ``shapes`` and ``stable``.

    Raises
    ------
    InvalidParameterError
        A pose of the wrong length or with non-finite entries.

    Examples
    --------
    >>> import numpy as np
    >>> import flexjoint as fj
    >>> arm = fj.ElasticJointArm.from_robot("planar2")
    >>> fj.held_motor_modes(arm, np.radians([60, -30])).frequencies_hz.round(2)   # [Hz]
    array([ 2.61, 10.99])
    """
    n = arm.n_joints
    q = np.asarray(q, dtype=float)
    if q.shape != (n,):
        raise InvalidParameterError(
            f"q must have {n} values (one per joint), got shape {q.shape}")
    if not np.all(np.isfinite(q)):
        raise InvalidParameterError(f"q must be finite, got {q.tolist()}")
    M = np.asarray(arm.links.mass_matrix(q), dtype=float)
    G = np.asarray(arm.links.gravity_jacobian(q), dtype=float)
    stiff = np.diag(arm.K) + 0.5 * (G + G.T)
    import scipy.linalg  # lazy: ~0.2 s of every CLI start otherwise (issue 13)

    w2, vec = scipy.linalg.eigh(stiff, 0.5 * (M + M.T))
    order = np.argsort(w2)
    w2 = w2[order]
    vec = vec[:, order]
    # sign convention: the largest component of each shape is positive
    idx = np.argmax(np.abs(vec), axis=0)
    vec = vec * np.sign(vec[idx, np.arange(n)])
    with np.errstate(invalid="ignore"):
        f = np.where(w2 > 0.0, np.sqrt(np.maximum(w2, 0.0)) / (2.0 * np.pi), np.nan)
    return HeldMotorModes(q=q.copy(), omega_squared=w2, frequencies_hz=f, shapes=vec,
                          stable=bool(np.all(w2 > 0.0)))
