"""The plant protocol, and the single-link flexible-joint manipulator (paper eqs. 1-2).

Every plant the simulator integrates satisfies :class:`Plant`: ``n`` joints, state
``x = (q, q̇, θ, θ̇)`` in blocks of ``n`` (shape ``(..., 4n)``: link angles, link rates, motor
angles, motor rates [rad, rad/s]), motor torque ``tau`` and motor-side disturbance ``d`` of
shape ``(..., n)`` [N·m]. For the single joint (``n = 1``) the state is the paper's
``(η, η̇, ϑ, ϑ̇)``.

:class:`FlexibleJoint` is the single joint of eq. 2 (parameters :class:`JointParams`, or
arrays of them for a batch of plants). The n-joint elastic-joint arm
(:class:`flexjoint.models.arm.ElasticJointArm`) satisfies the same protocol, so one driver,
one set of controllers and one metrics module serve both.

Eq. 18 (the motor angle that holds the link at rest at ``q``: ``θ = q + K⁻¹ g(q)``) lives in
one place: :meth:`Plant.static_motor_angle` (and its time derivatives along a plan,
:meth:`FlexibleJoint.static_motor_reference`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from flexjoint.errors import InvalidParameterError
from flexjoint.models.params import JointParams, JointParamsBatch

__all__ = [
    "Plant",
    "FlexibleJoint",
    "as_plant",
    "dynamics",
    "link_acceleration",
    "motor_acceleration",
    "equilibrium_motor_angle",
]


@runtime_checkable
class Plant(Protocol):
    """What the simulator needs of a plant (n joints, state ``(..., 4n)`` = (q, q̇, θ, θ̇)).

    Attributes / methods
    --------------------
    n_joints : int
        Number of joints ``n``.
    dynamics(t, x, tau, d=0.0) -> ndarray (..., 4n)
        ``dx/dt`` for state ``x`` (..., 4n), motor torque ``tau`` (..., n) [N·m] and motor-side
        disturbance ``d`` (..., n) [N·m].
    gravity(q) -> ndarray (..., n)
        Gravity torque ``g(q)`` on the links [N·m].
    static_motor_angle(q) -> ndarray (..., n)
        Motor angles that hold the links at rest at ``q``: ``θ = q + K⁻¹ g(q)`` (eq. 18).
    motor_model() -> (K, B)
        Joint stiffness [N·m/rad] and motor inertia [kg·m²] diagonals, each ``(n,)`` (or with
        a leading batch axis for a batch of plants).
    motor_drift(x) -> ndarray (..., n)
        ``B⁻¹ [K(θ − q) + D(θ̇ − q̇) + F_m θ̇]``: with it the motor-side error system of every
        joint is ``ë1 = φ + u − B⁻¹ d``, ``φ = θ̈_ref + motor_drift(x)``, ``τ = −B u`` (eq. 5).
    """

    n_joints: int

    def dynamics(self, t, x, tau, d=0.0) -> np.ndarray: ...

    def gravity(self, q) -> np.ndarray: ...

    def static_motor_angle(self, q) -> np.ndarray: ...

    def motor_model(self) -> tuple[np.ndarray, np.ndarray]: ...

    def motor_drift(self, x) -> np.ndarray: ...


def link_acceleration(eta, theta, K, J_l, Mgl):
    """η̈ = (K/J_l)(ϑ − η) − (Mgl/J_l) sin η (eq. 2, second line)."""
    return (K * (theta - eta) - Mgl * np.sin(eta)) / J_l


def motor_acceleration(eta, theta, tau, d, K, J_m):
    """ϑ̈ = τ_m/J_m + d/J_m − (K/J_m)(ϑ − η) (eq. 2, fourth line)."""
    return (tau + d - K * (theta - eta)) / J_m


class FlexibleJoint:
    """The single-link flexible-joint manipulator of eq. 2 as a :class:`Plant` (``n = 1``).

    Parameters
    ----------
    params : JointParams, sequence of JointParams, or JointParamsBatch
        One plant, or ``B`` plants simulated as a batch (their parameters become ``(B, 1)``
        arrays that broadcast against a state of shape ``(B, 4)``; a
        :class:`~flexjoint.models.params.JointParamsBatch` gives its columns directly).

    Notes
    -----
    ``J_l η̈ + Mgl sin η = K(ϑ − η)``, ``J_m ϑ̈ + K(ϑ − η) = τ + d`` (eq. 2, Table 1):
    η the link and ϑ the motor angle [rad], τ the motor torque and d the disturbance
    [N·m]. State ``(η, η̇, ϑ, ϑ̇)``.

    Examples
    --------
    >>> import flexjoint as fj
    >>> from flexjoint.models.plant import FlexibleJoint
    >>> plant = FlexibleJoint(fj.JointParams.paper())
    >>> plant.n_joints
    1
    """

    n_joints = 1

    def __init__(self, params: JointParams | Sequence[JointParams]):
        if isinstance(params, JointParamsBatch):     # columns: no per-run objects
            self.params = params
            self.batched = True
            self.K, self.J_m, self.J_l, self.Mgl = (params.K[:, None], params.J_m[:, None],
                                                    params.J_l[:, None], params.Mgl[:, None])
            return
        if isinstance(params, JointParams):
            self.params: tuple[JointParams, ...] = (params,)
            self.batched = False
            self.K, self.J_m, self.J_l, self.Mgl = (params.K, params.J_m, params.J_l,
                                                    params.Mgl)
        else:
            ps = tuple(params)
            if not ps or not all(isinstance(p, JointParams) for p in ps):
                raise InvalidParameterError(
                    "FlexibleJoint takes a JointParams or a non-empty sequence of them, got "
                    f"{type(params).__name__}; use JointParams.paper()")
            self.params = ps
            self.batched = True
            col = lambda name: np.array([getattr(p, name) for p in ps])[:, None]  # noqa: E731
            self.K, self.J_m, self.J_l, self.Mgl = (col("K"), col("J_m"), col("J_l"),
                                                    col("Mgl"))

    def __repr__(self) -> str:
        return f"FlexibleJoint({self.params[0] if not self.batched else list(self.params)!r})"

    def __len__(self) -> int:
        return len(self.params)

    # -- the protocol ------------------------------------------------------------------------
    def dynamics(self, t, x, tau, d=0.0) -> np.ndarray:
        """``dx/dt`` of eq. 2; ``x`` (..., 4), ``tau`` and ``d`` (..., 1) or broadcastable."""
        x = np.asarray(x, dtype=float)
        tau = np.asarray(tau, dtype=float)
        d = np.asarray(d, dtype=float)
        if x.ndim == 1 and tau.size == 1 and d.size == 1 and not self.batched:
            # one run: scalar arithmetic (numpy scalars, ~20x cheaper than 1-element arrays)
            eta, etad, theta, thetad = x
            tau_s, d_s = tau.reshape(-1)[0], d.reshape(-1)[0]
            return np.array([etad, link_acceleration(eta, theta, self.K, self.J_l, self.Mgl),
                             thetad, motor_acceleration(eta, theta, tau_s, d_s, self.K,
                                                        self.J_m)])
        eta, theta = x[..., 0:1], x[..., 2:3]
        a_link = link_acceleration(eta, theta, self.K, self.J_l, self.Mgl)
        a_motor = motor_acceleration(eta, theta, tau, d, self.K, self.J_m)
        return np.concatenate(np.broadcast_arrays(x[..., 1:2], a_link, x[..., 3:4], a_motor),
                              axis=-1)

    def gravity(self, q) -> np.ndarray:
        """``g(η) = Mgl sin η`` [N·m]."""
        return self.Mgl * np.sin(q)

    def static_deflection(self, q) -> np.ndarray:
        """``K⁻¹ g(η) = (Mgl/K) sin η`` [rad]: the joint deflection that holds the link at η."""
        return self.Mgl / self.K * np.sin(q)

    def static_motor_angle(self, q) -> np.ndarray:
        """``ϑ = η + (Mgl/K) sin η`` (eq. 18): the motor angle holding the link at rest at η."""
        return np.asarray(q, dtype=float) + self.static_deflection(q)

    def static_motor_reference(self, ref) -> np.ndarray:
        """Eq. 18 along a plan: ``ϑ̃ + (Mgl/K) sin ϑ̃`` and its first two time derivatives.

        ``ref`` (3, ...) holds the plan and its derivatives (the link is replaced by the plan:
        the feed-forward reading of eq. 18).
        """
        g = self.Mgl / self.K
        p, v, a = ref[0], ref[1], ref[2]
        cs = np.cos(p)
        sn = np.sin(p)
        return np.stack([p + g * sn, v * (1.0 + g * cs), a * (1.0 + g * cs) - g * sn * v * v])

    def measured_motor_command(self, x, ref) -> np.ndarray:
        """Eq. 18 with the measured link angle: ``ϑ̃ + (Mgl/K) sin η`` and two derivatives.

        The derivatives use the measured ``η̇`` and the model's ``η̈``. ``x`` (..., 4),
        ``ref`` (3, ..., 1) → (3, ..., 1).
        """
        g = self.Mgl / self.K
        eta, etad = x[..., 0:1], x[..., 1:2]
        sn, cs = np.sin(eta), np.cos(eta)
        etadd = link_acceleration(eta, x[..., 2:3], self.K, self.J_l, self.Mgl)
        return np.stack([ref[0] + g * sn, ref[1] + g * cs * etad,
                         ref[2] + g * (cs * etadd - sn * etad * etad)])

    def static_link_angle(self, theta) -> np.ndarray:
        """Link angle at rest for motor angle ϑ: η with ``K(ϑ − η) = Mgl sin η`` (Newton)."""
        g = self.Mgl / self.K
        theta = np.asarray(theta, dtype=float)
        eta = np.array(np.broadcast_to(theta, np.broadcast_shapes(theta.shape, np.shape(g))))
        for _ in range(50):
            f = eta + g * np.sin(eta) - theta
            eta = eta - f / (1.0 + g * np.cos(eta))
        return eta

    def motor_model(self) -> tuple[np.ndarray, np.ndarray]:
        """``(K, J_m)`` as arrays ``(1,)`` (or ``(B, 1)`` for a batch of plants)."""
        mm = self.__dict__.get("_motor_model")
        if mm is None:
            mm = (np.atleast_1d(np.asarray(self.K, float)),
                  np.atleast_1d(np.asarray(self.J_m, float)))
            for a in mm:
                a.setflags(write=False)
            self._motor_model = mm
        return mm

    def motor_drift(self, x) -> np.ndarray:
        """``(K/J_m)(ϑ − η)`` [rad/s²] (the plant part of φ in eq. 5), shape (..., 1)."""
        return self.K / self.J_m * (x[..., 2:3] - x[..., 0:1])

    def to_dict(self):
        """Parameters (one dict, or a list for a batch)."""
        d = [p.to_dict() for p in self.params]
        return d if self.batched else d[0]


def as_plant(obj, *, name: str = "plant") -> Plant:
    """The :class:`Plant` for ``obj``: a Plant itself, a :class:`JointParams` (one joint), a
    :class:`JointParamsBatch` (columns) or a non-empty sequence of JointParams (a batch of
    single joints).

    Parameters
    ----------
    obj : Plant, JointParams, JointParamsBatch or sequence of JointParams
        What the caller passed as a plant.
    name : str
        The argument's name in the error message.

    Returns
    -------
    Plant
        ``obj`` itself, or a :class:`FlexibleJoint` of the parameters.

    Raises
    ------
    InvalidParameterError
        Anything else (the message names ``name`` and the accepted types).

    Examples
    --------
    >>> import flexjoint as fj
    >>> from flexjoint.models.plant import as_plant
    >>> p = fj.JointParams.paper()
    >>> type(as_plant(p)).__name__, as_plant([p, p]).batched
    ('FlexibleJoint', True)
    """
    if isinstance(obj, (JointParams, JointParamsBatch)):
        return FlexibleJoint(obj)
    if isinstance(obj, Sequence) and not isinstance(obj, str) and len(obj) > 0 and all(
            isinstance(p, JointParams) for p in obj):
        return FlexibleJoint(obj)
    if isinstance(obj, Plant) and not isinstance(obj, type):
        return obj
    raise InvalidParameterError(
        f"{name} must be a JointParams (the single joint), a sequence of them (a batch of "
        f"plants) or a Plant (e.g. ElasticJointArm), got {type(obj).__name__}; use "
        "JointParams.paper()")


def dynamics(t, x, tau, params: JointParams, d=0.0):
    """Right-hand side ``dx/dt`` of eq. 2 for the single joint.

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
        ``(η̇, η̈, ϑ̇, ϑ̈)`` [rad/s, rad/s²].

    Examples
    --------
    Held at rest with the motor at the static angle of eq. 18 and the matching torque:

    >>> import math
    >>> import flexjoint as fj
    >>> p = fj.JointParams.paper()
    >>> eta = math.radians(30)
    >>> theta = eta + p.Mgl / p.K * math.sin(eta)
    >>> xdot = fj.dynamics(0.0, [eta, 0.0, theta, 0.0], p.Mgl * math.sin(eta), p)
    >>> [abs(round(float(v), 12)) for v in xdot]
    [0.0, 0.0, 0.0, 0.0]
    """
    x = np.asarray(x, dtype=float)
    return FlexibleJoint(params).dynamics(t, x, np.asarray(tau, float)[..., None],
                                          np.asarray(d, float)[..., None])


def equilibrium_motor_angle(eta, params: JointParams):
    """Motor angle that holds the link at rest at ``eta``: ϑ = η + (Mgl/K) sin η (eq. 18)."""
    return FlexibleJoint(params).static_motor_angle(eta)
