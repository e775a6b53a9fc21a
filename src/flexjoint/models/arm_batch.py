"""A batch of elastic-joint arms of one structure: ``simulate(ArmBatch(arms), ...)`` runs
them in one call (issue 25).

The arms share the joint count and the kind of links (closed-form planar2, or the same URDF
file); stiffness, damping, motor inertia, friction, limits and the payload may differ per arm
(e.g. the stiffness band and payload cases of ``arm compare``). The compiled arm backends run
every arm with exactly the scalar code of a single run (``numba.prange``), so a batch equals
the arms simulated one by one bit for bit.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from flexjoint.errors import InvalidParameterError
from flexjoint.models.arm import ElasticJointArm

__all__ = ["ArmBatch"]


class ArmBatch(Sequence):
    """``B`` :class:`~flexjoint.models.arm.ElasticJointArm` of one structure, as one plant.

    Parameters
    ----------
    arms : sequence of ElasticJointArm
        At least one; the same joint count and links type (``Planar2Links``, or
        ``URDFLinks`` of the same file).

    Raises
    ------
    InvalidParameterError
        An empty batch, a member that is not an ElasticJointArm, or arms of different
        structure (the message names the first mismatching arm).

    Examples
    --------
    >>> import flexjoint as fj
    >>> from flexjoint.models.arm_batch import ArmBatch
    >>> arm = fj.ElasticJointArm.from_robot("planar2")
    >>> batch = ArmBatch([arm, arm.replace(K=arm.K * 0.8)])
    >>> len(batch), batch.n_joints
    (2, 2)
    """

    def __init__(self, arms):
        arms = tuple(arms) if isinstance(arms, Sequence) and not isinstance(arms, str) else None
        if not arms:
            raise InvalidParameterError(
                "ArmBatch needs a non-empty sequence of ElasticJointArm; pass [arm, ...]")
        for i, a in enumerate(arms):
            if not isinstance(a, ElasticJointArm):
                raise InvalidParameterError(
                    f"ArmBatch: arm {i} is a {type(a).__name__}, not an ElasticJointArm; pass "
                    "arms only (e.g. perturbed_arm(arm, stiffness_scale=0.8))")
        first = arms[0]
        for i, a in enumerate(arms[1:], start=1):
            why = _structure_mismatch(first, a)
            if why:
                raise InvalidParameterError(
                    f"ArmBatch: arm {i} ({a.name}) differs in structure from arm 0 "
                    f"({first.name}): {why}; a batch takes arms of one structure (simulate the "
                    "others in their own call)")
        self.arms = arms

    def __len__(self) -> int:
        return len(self.arms)

    def __getitem__(self, i):
        return self.arms[i]

    @property
    def n_joints(self) -> int:
        return self.arms[0].n_joints

    @property
    def name(self) -> str:
        return f"ArmBatch[{len(self.arms)} x {self.arms[0].name}]"

    # the Plant protocol, arm by arm over the leading batch axis of ``x`` (..., B, 4n)
    def _each(self, fn, x, *rest):
        x = np.asarray(x, dtype=float)
        return np.stack([fn(a, x[..., i, :], *(np.asarray(r)[..., i, :] if np.ndim(r) >= 2
                                              else r for r in rest))
                         for i, a in enumerate(self.arms)], axis=-2)

    def dynamics(self, t, x, tau, d=0.0) -> np.ndarray:
        return self._each(lambda a, xx, tt, dd: a.dynamics(t, xx, tt, dd), x, tau, d)

    def gravity(self, q) -> np.ndarray:
        return self._each(lambda a, qq: a.gravity(qq), q)

    def static_motor_angle(self, q) -> np.ndarray:
        return self._each(lambda a, qq: a.static_motor_angle(qq), q)

    def motor_model(self) -> tuple[np.ndarray, np.ndarray]:
        return (np.stack([a.K for a in self.arms]), np.stack([a.B for a in self.arms]))

    def motor_drift(self, x) -> np.ndarray:
        return self._each(lambda a, xx: a.motor_drift(xx), x)

    def __repr__(self) -> str:
        return self.name


def _structure_mismatch(a: ElasticJointArm, b: ElasticJointArm) -> str:
    """Why ``b`` cannot share a batch with ``a`` ('' = it can)."""
    if a.n_joints != b.n_joints:
        return f"{b.n_joints} joints, not {a.n_joints}"
    if type(a.links) is not type(b.links):
        return f"links {type(b.links).__name__}, not {type(a.links).__name__}"
    pa, pb = getattr(a.links, "path", None), getattr(b.links, "path", None)
    if pa != pb:
        return f"URDF {pb}, not {pa}"
    return ""
