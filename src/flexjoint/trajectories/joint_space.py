"""Joint-space plans: one rest-to-rest :class:`~flexjoint.trajectories.base.Trajectory` per joint.

``JointSpacePlan.evaluate(t, order)`` returns shape ``(order + 1, *t.shape, n)``: row ``k`` is
the ``k``-th time derivative of the n link angles [rad/s^k]. Built from the single-joint
families (quintic, HOTP, cubic, the degree-9 flatness polynomial, or any Trajectory).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from flexjoint.errors import InvalidParameterError, check_array, check_int, check_positive
from flexjoint.trajectories.base import Trajectory
from flexjoint.trajectories.flatness import FLAT_LINK_COEFFICIENTS
from flexjoint.trajectories.polynomial import HOTP, Cubic, PolynomialTrajectory

__all__ = ["JointSpacePlan", "PLAN_FAMILIES", "joint_plan"]

#: names accepted by :func:`joint_plan` (and ``flexjoint arm track --plan``)
PLAN_FAMILIES = ("flat9", "quintic", "hotp", "cubic")


class JointSpacePlan:
    """n per-joint trajectories evaluated together.

    Parameters
    ----------
    trajectories : sequence of Trajectory
        One per joint (each holds its start before 0 and its end after its own ``t_f``).

    Raises
    ------
    InvalidParameterError
        An empty sequence or an entry that is not a Trajectory.

    Examples
    --------
    >>> import flexjoint as fj
    >>> plan = fj.JointSpacePlan([fj.quintic(1.0, 0.0, 1.0), fj.quintic(2.0, 0.0, -1.0)])
    >>> plan.n_joints, plan.t_f                     # t_f: the longest joint's [s]
    (2, 2.0)
    """

    def __init__(self, trajectories: Sequence[Trajectory]):
        trajs = tuple(trajectories)
        if not trajs:
            raise InvalidParameterError("a joint-space plan needs at least one trajectory")
        for i, tr in enumerate(trajs):
            if not isinstance(tr, Trajectory):
                raise InvalidParameterError(
                    f"trajectories[{i}] must be a Trajectory, got {type(tr).__name__}")
        self.trajectories = trajs
        self.n_joints = len(trajs)
        self.max_order = min(tr.max_order for tr in trajs)

    @property
    def t_f(self) -> float:
        """End of the longest joint motion [s]."""
        return max(tr.t_f for tr in self.trajectories)

    @property
    def start(self) -> np.ndarray:
        return np.array([tr.start for tr in self.trajectories])

    @property
    def end(self) -> np.ndarray:
        return np.array([tr.end for tr in self.trajectories])

    def evaluate(self, t, order: int = 2) -> np.ndarray:
        """Angles and derivatives, shape ``(order + 1, *np.shape(t), n)``.

        Parameters
        ----------
        t : float or array_like
            Times [s].
        order : int
            Highest derivative, ``<= max_order``.

        Returns
        -------
        numpy.ndarray
            ``q, q̇, ...`` [rad, rad/s, ...], shape ``(order + 1, *np.shape(t), n)``.

        Raises
        ------
        InvalidParameterError
            ``order`` above ``max_order`` (the least smooth joint's).

        Examples
        --------
        >>> import numpy as np
        >>> import flexjoint as fj
        >>> plan = fj.joint_plan("quintic", np.radians([0, 0]), np.radians([60, -30]), 1.5)
        >>> np.degrees(plan.evaluate([0.0, 0.75, 1.5], 0)[0]).round(4).tolist()   # [deg]
        [[0.0, 0.0], [30.0, -15.0], [60.0, -30.0]]
        """
        order = check_int("order", order, minimum=0)
        if order > self.max_order:
            raise InvalidParameterError(
                f"order must be <= {self.max_order} for this plan (its least smooth joint), got "
                f"{order}; use a higher-degree family such as 'flat9'")
        t = check_array("t", t)
        return np.stack([tr.evaluate(t, order) for tr in self.trajectories], axis=-1)

    def __call__(self, t) -> np.ndarray:
        return self.evaluate(t, 0)[0]

    def __repr__(self) -> str:
        return f"JointSpacePlan({list(self.trajectories)!r})"


def joint_plan(family: str, start, goal, t_f, *, eps6: float = 0.0) -> JointSpacePlan:
    """Rest-to-rest plan of one family for every joint.

    Parameters
    ----------
    family : {"flat9", "quintic", "hotp", "cubic"}
        ``flat9``: degree-9 polynomial with zero 1st-4th derivatives at both ends (the
        smoothest; needed by the exact feedforward, which uses the 4th derivative);
        ``quintic``; ``hotp`` (eq. 47 with ``eps6``); ``cubic`` (ref. [10]).
    start, goal : array_like, shape (n,)
        Link angles [rad].
    t_f : float or array_like, shape (n,)
        Duration per joint (one value: shared) [s].
    eps6 : float
        HOTP coefficient (family ``hotp`` only).

    Returns
    -------
    JointSpacePlan
        One plan per joint; ``evaluate(t, order)`` has shape ``(order + 1, *t.shape, n)``
        [rad, rad/s, ...].

    Raises
    ------
    InvalidParameterError
        ``start``/``goal`` of different lengths, a ``t_f`` <= 0 s or of the wrong length, an
        unknown ``family``.

    Examples
    --------
    The planar2 move (0, 0)° → (60, −30)° in 1.5 s:

    >>> import math
    >>> import numpy as np
    >>> import flexjoint as fj
    >>> plan = fj.joint_plan("flat9", [0.0, 0.0], [math.radians(60), math.radians(-30)], 1.5)
    >>> plan.n_joints, plan.t_f
    (2, 1.5)
    >>> np.degrees(plan.evaluate(np.array([1.5]), 0)[0, 0]).round(6).tolist()
    [60.0, -30.0]
    """
    start = check_array("start", start, ndim=1)
    goal = check_array("goal", goal, ndim=1)
    if start.shape != goal.shape:
        raise InvalidParameterError(
            f"start and goal must have the same number of joints, got {start.size} and "
            f"{goal.size}")
    tf = np.broadcast_to(np.asarray(t_f, dtype=float), start.shape) if np.ndim(t_f) == 0 \
        else check_array("t_f", t_f, ndim=1)
    if tf.shape != start.shape:
        raise InvalidParameterError(
            f"t_f has {tf.size} values, expected {start.size} (one per joint) or 1")
    trajs = []
    for i in range(start.size):
        d = check_positive(f"t_f[{i}]", float(tf[i]), unit="s")
        a, b = float(start[i]), float(goal[i])
        if family == "flat9":
            trajs.append(PolynomialTrajectory(FLAT_LINK_COEFFICIENTS, d, a, b))
        elif family == "quintic":
            trajs.append(HOTP(0.0, d, a, b))
        elif family == "hotp":
            trajs.append(HOTP(eps6, d, a, b))
        elif family == "cubic":
            trajs.append(Cubic(d, a, b))
        else:
            raise InvalidParameterError(
                f"unknown plan family {family!r}; use one of {', '.join(PLAN_FAMILIES)}")
    return JointSpacePlan(trajs)
