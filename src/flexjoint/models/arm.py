"""The n-joint elastic-joint arm (Spong's reduced model) as a plant of the ``Plant`` protocol.

    M(q) q̈ + c(q, q̇) + g(q) + D_l q̇ = K (θ − q) + D (θ̇ − q̇)
    B θ̈ + K (θ − q) + D (θ̇ − q̇) + F_m θ̇ = sat(τ) + d

with diagonal joint stiffness ``K`` [N·m/rad], joint damping ``D`` [N·m·s/rad], motor
inertia ``B`` reflected through the gear ratio [kg·m²], link damping ``D_l`` and motor viscous
friction ``F_m`` [N·m·s/rad], and per-joint torque limits (``sat`` clips to ``±torque_limit``;
none by default). State ``x = (q, q̇, θ, θ̇)`` in blocks of n: ``x[..., 0:n] = q``,
``x[..., n:2n] = q̇``, ``x[..., 2n:3n] = θ``, ``x[..., 3n:4n] = θ̇``; for n = 1 this is the
single joint's (η, η̇, ϑ, ϑ̇) of eq. 2 (identity tested to 1e-12).

Motor-side error system (per joint, as eq. 5): with ``τ = −B u``, ``e1 = θ_ref − θ``,
``e2 = θ̇_ref − θ̇``: ``ė2 = u + φ − B⁻¹d`` where ``φ = θ̈_ref + motor_drift(x)`` and
``motor_drift(x) = B⁻¹[K(θ − q) + D(θ̇ − q̇) + F_m θ̇]``.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from flexjoint.errors import (
    InvalidParameterError,
    UnknownOptionError,
    reject_unknown,
    suggest_keywords,
)
from flexjoint.models.links import LinkDynamics, Planar2Links, SingleLink, URDFLinks
from flexjoint.models.plant import Plant

__all__ = ["Plant", "ElasticJointArm", "BUILTIN_ROBOTS", "robot_data_dir", "PER_JOINT_OPTIONS",
           "perturbed_arm", "joint_limits", "check_joint_limits", "assumed_parameters",
           "assumption_note"]

#: names accepted by :meth:`ElasticJointArm.from_robot`
BUILTIN_ROBOTS = ("planar2", "ur5", "panda")

#: per-joint options (TOML keys and ``from_robot`` overrides)
PER_JOINT_OPTIONS = ("K", "B", "D", "D_l", "F_m", "torque_limit", "gear_ratio", "motor_inertia")

_UNITS = {"K": "N·m/rad", "B": "kg·m²", "D": "N·m·s/rad", "D_l": "N·m·s/rad",
          "F_m": "N·m·s/rad", "torque_limit": "N·m", "gear_ratio": "", "motor_inertia": "kg·m²"}


def robot_data_dir() -> Path:
    """Folder of the shipped robot files (URDFs and ``robots.toml``)."""
    return Path(__file__).resolve().parent.parent / "data" / "robots"


def _per_joint(name: str, value, n: int, *, positive: bool = False, allow_inf: bool = False,
               context: str = "") -> np.ndarray:
    """One value per joint (a single value is broadcast); errors name the option and the count."""
    where = f" {context}" if context else ""
    unit = _UNITS.get(name, "")
    if isinstance(value, str):
        value = [value]
    try:
        arr = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InvalidParameterError(
            f"{name}{where} must be numbers (one per joint, {n} joints), got {value!r}") from None
    if arr.size == 1 and n != 1:
        arr = np.full(n, arr[0])
    if arr.size != n:
        raise InvalidParameterError(
            f"{name}{where} has {arr.size} values, expected {n} (one per joint) or 1 (same for "
            f"every joint); pass {n} values")
    for i, v in enumerate(arr):
        if math.isnan(v) or (math.isinf(v) and not allow_inf):
            raise InvalidParameterError(f"{name}[{i}]{where} must be finite, got {v!r}")
        if positive and not v > 0.0:
            raise InvalidParameterError(
                f"{name}[{i}]{where} must be > 0 {unit}, got {v!r}; pass a positive value")
        if not positive and v < 0.0:
            raise InvalidParameterError(f"{name}[{i}]{where} must be >= 0 {unit}, got {v!r}")
    return arr


@suggest_keywords
@dataclass(frozen=True, eq=False)
class ElasticJointArm:
    """n-joint elastic-joint arm (Spong's reduced model) over a :class:`LinkDynamics`.

    Parameters
    ----------
    links : LinkDynamics
        Rigid link dynamics (``Planar2Links``, ``URDFLinks``, ``SingleLink``...).
    K : array_like, shape (n,)
        Joint stiffness [N·m/rad], > 0.
    B : array_like, shape (n,)
        Motor inertia reflected to the link side [kg·m²], > 0.
    D : array_like, shape (n,), optional
        Joint damping [N·m·s/rad], >= 0 (default 0).
    D_l : array_like, shape (n,), optional
        Link viscous damping [N·m·s/rad], >= 0 (default 0).
    F_m : array_like, shape (n,), optional
        Motor viscous friction [N·m·s/rad], >= 0 (default 0).
    torque_limit : array_like, shape (n,), optional
        Motor torque limits [N·m], > 0; ``inf`` (default) = no saturation.
    gear_ratio : array_like, shape (n,), optional
        Transmission ratios (metadata, reported by ``describe``).
    name : str
        Label used in results.

    Raises
    ------
    InvalidParameterError
        A value out of its range or an array of the wrong length (named in the message).

    Examples
    --------
    >>> import numpy as np
    >>> import flexjoint as fj
    >>> arm = fj.ElasticJointArm.from_robot("planar2")      # built-in two-link arm
    >>> arm.name, arm.n_joints, arm.K.tolist()              # K [N·m/rad] per joint
    ('planar2', 2, [200.0, 100.0])
    >>> arm.rest_state(np.radians([10, 0])).shape           # (q, q̇, θ, θ̇) at rest
    (8,)
    """

    links: LinkDynamics
    K: Any
    B: Any
    D: Any = 0.0
    D_l: Any = 0.0
    F_m: Any = 0.0
    torque_limit: Any = math.inf
    gear_ratio: Any = None
    name: str = "arm"
    n_joints: int = field(init=False)

    def __post_init__(self) -> None:
        if not isinstance(self.links, LinkDynamics):
            raise InvalidParameterError(
                f"links must implement LinkDynamics (mass_matrix, bias, gravity, acceleration, "
                f"...), got {type(self.links).__name__}; use Planar2Links() or URDFLinks(path)")
        n = int(self.links.n_joints)
        set_ = object.__setattr__
        set_(self, "n_joints", n)
        set_(self, "K", _per_joint("K", self.K, n, positive=True))
        set_(self, "B", _per_joint("B", self.B, n, positive=True))
        for key in ("D", "D_l", "F_m"):
            set_(self, key, _per_joint(key, getattr(self, key), n))
        set_(self, "torque_limit", _per_joint("torque_limit", self.torque_limit, n,
                                              positive=True, allow_inf=True))
        if self.gear_ratio is not None:
            set_(self, "gear_ratio", _per_joint("gear_ratio", self.gear_ratio, n, positive=True))

    # -- state helpers ---------------------------------------------------------------------
    def split(self, x):
        """``(q, q̇, θ, θ̇)`` views of a state ``(..., 4n)``.

        Parameters
        ----------
        x : array_like
            State ``(q, q̇, θ, θ̇)`` [rad, rad/s, rad, rad/s], shape ``(..., 4n)``.

        Returns
        -------
        tuple of numpy.ndarray
            ``q, q̇, θ, θ̇``, each ``(..., n)``.

        Raises
        ------
        InvalidParameterError
            A trailing axis that is not ``4n`` long.

        Examples
        --------
        >>> import flexjoint as fj
        >>> arm = fj.ElasticJointArm.from_robot("planar2")
        >>> q, qd, th, thd = arm.split(arm.rest_state([0.3, 0.5]))
        >>> th.round(4).tolist()                                # θ [rad]
        [0.3537, 0.5137]
        """
        x = np.asarray(x, dtype=float)
        n = self.n_joints
        if x.ndim == 0 or x.shape[-1] != 4 * n:
            raise InvalidParameterError(
                f"state x must have a trailing axis of length 4n = {4 * n} (q, q', theta, "
                f"theta' for {n} joints), got shape {x.shape}")
        return x[..., :n], x[..., n:2 * n], x[..., 2 * n:3 * n], x[..., 3 * n:]

    def rest_state(self, q) -> np.ndarray:
        """State at rest at link angles ``q`` with the motors at :meth:`static_motor_angle`.

        Parameters
        ----------
        q : array_like
            Link angles [rad], shape ``(..., n)``.

        Returns
        -------
        numpy.ndarray
            State ``(q, 0, θ, 0)``, shape ``(..., 4n)``.

        Examples
        --------
        >>> import flexjoint as fj
        >>> arm = fj.ElasticJointArm.from_robot("planar2")
        >>> arm.rest_state([0.3, 0.5]).round(4).tolist()
        [0.3, 0.5, 0.0, 0.0, 0.3537, 0.5137, 0.0, 0.0]
        """
        q = np.asarray(q, dtype=float)
        z = np.zeros_like(q)
        return np.concatenate([q, z, self.static_motor_angle(q), z], axis=-1)

    # -- the Plant protocol -------------------------------------------------------------------
    def clip_torque(self, tau) -> np.ndarray:
        """``sat(τ)``: ``τ`` clipped to ``±torque_limit`` [N·m].

        Parameters
        ----------
        tau : array_like
            Motor torques [N·m], shape ``(..., n)``.

        Returns
        -------
        numpy.ndarray
            The clipped torques [N·m] (``tau`` itself when no joint has a limit).

        Examples
        --------
        >>> import flexjoint as fj
        >>> arm = fj.ElasticJointArm.from_robot("planar2")
        >>> arm.replace(torque_limit=[20.0, 5.0]).clip_torque([100.0, -3.0]).tolist()
        [20.0, -3.0]
        """
        tau = np.asarray(tau, dtype=float)
        lim = self.torque_limit
        if np.all(np.isinf(lim)):
            return tau
        return np.clip(tau, -lim, lim)

    def saturated(self, tau) -> np.ndarray:
        """Boolean mask ``(..., n)``: ``True`` where ``|τ|`` exceeds the joint's torque limit.

        Parameters
        ----------
        tau : array_like
            Motor torques [N·m], shape ``(..., n)``.

        Returns
        -------
        numpy.ndarray of bool
            Shape ``(..., n)``.

        Examples
        --------
        >>> import flexjoint as fj
        >>> arm = fj.ElasticJointArm.from_robot("planar2")
        >>> arm.replace(torque_limit=[20.0, 5.0]).saturated([100.0, -3.0]).tolist()
        [True, False]
        """
        return np.abs(np.asarray(tau, dtype=float)) > self.torque_limit

    def link_torque(self, x) -> np.ndarray:
        """Torque the springs and dampers apply to the links ``K(θ−q) + D(θ̇−q̇) − D_l q̇``.

        Parameters
        ----------
        x : array_like
            State ``(q, q̇, θ, θ̇)`` [rad, rad/s], shape ``(..., 4n)``.

        Returns
        -------
        numpy.ndarray
            Link-side joint torques [N·m], shape ``(..., n)``.

        Examples
        --------
        >>> import numpy as np
        >>> import flexjoint as fj
        >>> arm = fj.ElasticJointArm.from_robot("planar2")
        >>> x = arm.rest_state([0.3, 0.5])              # at rest the springs carry g(q)
        >>> bool(np.allclose(arm.link_torque(x), arm.gravity([0.3, 0.5])))
        True
        """
        q, qd, th, thd = self.split(x)
        return self.K * (th - q) + self.D * (thd - qd) - self.D_l * qd

    def dynamics(self, t, x, tau, d=0.0) -> np.ndarray:
        """``dx/dt`` of the elastic-joint arm (torque saturation applied here).

        Parameters
        ----------
        t : float
            Time [s] (unused: time invariant).
        x : array_like, shape (..., 4n)
            State ``(q, q̇, θ, θ̇)`` [rad, rad/s].
        tau : array_like, shape (..., n)
            Commanded motor torques [N·m] (clipped to ``±torque_limit``).
        d : array_like, shape (..., n), optional
            Motor-side disturbance torques [N·m].

        Returns
        -------
        ndarray, shape (..., 4n)

        Examples
        --------
        >>> import numpy as np
        >>> import flexjoint as fj
        >>> arm = fj.ElasticJointArm.from_robot("planar2")
        >>> x = arm.rest_state([0.3, 0.5])              # at rest, motors holding g(q)
        >>> bool(np.allclose(arm.dynamics(0.0, x, arm.gravity([0.3, 0.5])), 0.0))
        True
        """
        q, qd, th, thd = self.split(x)
        n = self.n_joints
        tau = self.clip_torque(np.broadcast_to(np.asarray(tau, dtype=float),
                                               np.broadcast_shapes(np.shape(tau), (n,))))
        spring = self.K * (th - q) + self.D * (thd - qd)
        qdd = self.links.acceleration(q, qd, spring - self.D_l * qd)
        thdd = (tau + d - spring - self.F_m * thd) / self.B
        shape = np.broadcast_shapes(np.shape(x)[:-1], np.shape(qdd)[:-1], np.shape(thdd)[:-1])
        out = np.empty(shape + (4 * n,))
        out[..., :n] = qd
        out[..., n:2 * n] = qdd
        out[..., 2 * n:3 * n] = thd
        out[..., 3 * n:] = thdd
        return out

    def gravity(self, q) -> np.ndarray:
        """Gravity torques ``g(q)`` [N·m], ``(..., n)``.

        Parameters
        ----------
        q : array_like
            Link angles [rad], shape ``(..., n)``.

        Returns
        -------
        numpy.ndarray
            Shape ``(..., n)`` (the link model's ``gravity``).

        Examples
        --------
        >>> import flexjoint as fj
        >>> arm = fj.ElasticJointArm.from_robot("planar2")
        >>> arm.gravity([0.3, 0.5]).round(4).tolist()
        [10.7388, 1.3669]
        """
        return self.links.gravity(q)

    def static_motor_angle(self, q) -> np.ndarray:
        """Motor angles holding the links at rest at ``q``: ``θ = q + K⁻¹ g(q)`` (eq. 18) [rad].

        Parameters
        ----------
        q : array_like
            Link angles [rad], shape ``(..., n)``.

        Returns
        -------
        numpy.ndarray
            Motor angles ``θ`` [rad], shape ``(..., n)``.

        Examples
        --------
        >>> import flexjoint as fj
        >>> arm = fj.ElasticJointArm.from_robot("planar2")
        >>> arm.static_motor_angle([0.3, 0.5]).round(4).tolist()
        [0.3537, 0.5137]
        """
        q = np.asarray(q, dtype=float)
        return q + self.links.gravity(q) / self.K

    def static_motor_reference(self, ref) -> np.ndarray:
        """Eq. 18 along a plan: ``θ = q + K⁻¹ g(q)`` and its two time derivatives.

        ``ref`` ``(3, ..., n)`` = plan ``(q, q̇, q̈)``; returns ``(3, ..., n)``
        (``feedforward="static"`` of :func:`flexjoint.simulate`).

        Parameters
        ----------
        ref : array_like
            Plan ``q, q̇, q̈`` [rad, rad/s, rad/s²], shape ``(3, ..., n)``.

        Returns
        -------
        numpy.ndarray
            Motor reference ``θ, θ̇, θ̈`` [rad, rad/s, rad/s²], shape ``(3, ..., n)``.

        Examples
        --------
        >>> import flexjoint as fj
        >>> arm = fj.ElasticJointArm.from_robot("planar2")
        >>> ref = [[0.3, 0.5], [1.0, -0.5], [0.0, 0.0]]
        >>> arm.static_motor_reference(ref).round(4).tolist()
        [[0.3537, 0.5137], [0.982, -0.507], [-0.0486, -0.0034]]
        """
        ref = np.asarray(ref, dtype=float)
        return ref[:3] + self.links.gravity_derivatives(ref[:3]) / self.K

    def motor_model(self) -> tuple[np.ndarray, np.ndarray]:
        """``(K, B)`` diagonals, each ``(n,)`` [N·m/rad, kg·m²].

        Returns
        -------
        tuple of numpy.ndarray
            Copies of ``K`` [N·m/rad] and ``B`` [kg·m²].

        Examples
        --------
        >>> import flexjoint as fj
        >>> arm = fj.ElasticJointArm.from_robot("planar2")
        >>> [v.tolist() for v in arm.motor_model()]
        [[200.0, 100.0], [0.05, 0.02]]
        """
        return self.K.copy(), self.B.copy()

    def motor_drift(self, x) -> np.ndarray:
        """``B⁻¹[K(θ−q) + D(θ̇−q̇) + F_m θ̇]`` [rad/s²] (``θ̈ = B⁻¹(τ + d) − drift``).

        Parameters
        ----------
        x : array_like
            State ``(q, q̇, θ, θ̇)`` [rad, rad/s], shape ``(..., 4n)``.

        Returns
        -------
        numpy.ndarray
            Shape ``(..., n)`` [rad/s²].

        Examples
        --------
        >>> import flexjoint as fj
        >>> arm = fj.ElasticJointArm.from_robot("planar2")
        >>> arm.motor_drift(arm.rest_state([0.3, 0.5])).round(4).tolist()   # B⁻¹ g(q)
        [214.7758, 68.3469]
        """
        q, qd, th, thd = self.split(x)
        return (self.K * (th - q) + self.D * (thd - qd) + self.F_m * thd) / self.B

    # -- construction ---------------------------------------------------------------------------
    def replace(self, **changes) -> ElasticJointArm:
        """A copy with some fields changed (unknown names rejected).

        Parameters
        ----------
        **changes
            New values of ``links``, ``K``, ``B``, ``D``, ``D_l``, ``F_m``, ``torque_limit``,
            ``gear_ratio`` or ``name`` (units as in the class parameters).

        Returns
        -------
        ElasticJointArm
            A new, checked arm; ``self`` is unchanged.

        Raises
        ------
        UnknownOptionError
            A name that is not a field (the message suggests the closest one).

        Examples
        --------
        >>> import flexjoint as fj
        >>> arm = fj.ElasticJointArm.from_robot("planar2")
        >>> arm.replace(K=[400.0, 200.0], name="stiff").K.tolist()
        [400.0, 200.0]
        """
        allowed = ("links", "K", "B", "D", "D_l", "F_m", "torque_limit", "gear_ratio", "name")
        reject_unknown(changes, allowed, context="ElasticJointArm.replace")
        kw = {k: getattr(self, k) for k in allowed}
        kw.update(changes)
        return ElasticJointArm(**kw)

    def perturbed(self, *, stiffness_scale: float = 1.0,
                  payload_scale: float = 1.0) -> ElasticJointArm:
        """A copy with every joint stiffness and/or the payload scaled (:func:`perturbed_arm`).

        Parameters
        ----------
        stiffness_scale : float
            Factor on every joint stiffness ``K`` [-], > 0.
        payload_scale : float
            Factor on the last link's mass and inertia [-], > 0.

        Returns
        -------
        ElasticJointArm
            A new arm (``self`` with both scales 1).

        Examples
        --------
        >>> import flexjoint as fj
        >>> arm = fj.ElasticJointArm.from_robot("planar2")
        >>> heavy = arm.perturbed(payload_scale=1.5)
        >>> heavy.name, heavy.links.m2                 # m2 [kg]
        ('planar2[payload×1.5]', 1.5)
        """
        return perturbed_arm(self, stiffness_scale=stiffness_scale, payload_scale=payload_scale)

    def describe(self) -> dict[str, Any]:
        """Plain-data summary (JSON friendly).

        Returns
        -------
        dict
            ``name``, ``joints``, ``links`` (its repr) and the per-joint lists ``K``, ``B``,
            ``D``, ``D_l``, ``F_m``, ``torque_limit``, ``gear_ratio`` (SI units).

        Examples
        --------
        >>> import flexjoint as fj
        >>> arm = fj.ElasticJointArm.from_robot("planar2")
        >>> info = arm.describe()
        >>> info["joints"], info["K"]
        (2, [200.0, 100.0])
        """
        out = {"name": self.name, "joints": self.n_joints, "links": repr(self.links)}
        for key in ("K", "B", "D", "D_l", "F_m", "torque_limit"):
            out[key] = [float(v) for v in getattr(self, key)]
        out["gear_ratio"] = None if self.gear_ratio is None else [float(v)
                                                                   for v in self.gear_ratio]
        return out

    @classmethod
    def single_joint(cls, params) -> ElasticJointArm:
        """The arm with one link equal to the single flexible joint of ``JointParams``.

        Parameters
        ----------
        params : JointParams
            The joint: ``K`` [N·m/rad], ``J_m`` [kg·m²] (becomes ``B``), ``J_l`` [kg·m²] and
            ``Mgl`` [N·m] (the :class:`SingleLink`).

        Returns
        -------
        ElasticJointArm
            A one-joint arm named ``"single-joint"``.

        Examples
        --------
        >>> import flexjoint as fj
        >>> p = fj.JointParams(K=100.0, J_m=1.0, J_l=8.0, Mgl=10.0)
        >>> arm = fj.ElasticJointArm.single_joint(p)
        >>> arm.n_joints, arm.links, arm.K.tolist(), arm.B.tolist()
        (1, SingleLink(J_l=8.0, Mgl=10.0), [100.0], [1.0])
        """
        return cls(SingleLink.from_params(params), K=[params.K], B=[params.J_m],
                   name="single-joint")

    @classmethod
    def from_robot(cls, robot: str | Path, **overrides) -> ElasticJointArm:
        """A built-in robot (``"planar2"``, ``"ur5"``, ``"panda"``), a ``.urdf`` or a ``.toml``.

        ``overrides`` are per-joint options (:data:`PER_JOINT_OPTIONS`): one value per joint or
        a single value for all. A URDF without a TOML needs ``K`` and ``B`` (or ``gear_ratio``
        and ``motor_inertia``). ``links=`` replaces the link model of a built-in robot.

        Parameters
        ----------
        robot : str or Path
            A built-in name (case-insensitive), or the path of a ``.urdf`` or ``.toml`` file.
        **overrides
            Per-joint values: ``K`` [N·m/rad], ``B`` [kg·m²], ``D``, ``D_l``, ``F_m``
            [N·m·s/rad], ``torque_limit`` [N·m], ``gear_ratio`` [-], ``motor_inertia``
            [kg·m²] (``B = gear_ratio² motor_inertia``); or ``links``.

        Returns
        -------
        ElasticJointArm

        Raises
        ------
        InvalidParameterError
            An unknown robot, a file that cannot be read, a value out of range, or a URDF
            without ``K``/``B``.
        UnknownOptionError
            An option that is not a per-joint option.

        Examples
        --------
        >>> import flexjoint as fj
        >>> arm = fj.ElasticJointArm.from_robot("planar2", K=300.0)   # one K for both joints
        >>> arm.name, arm.K.tolist(), arm.B.tolist()
        ('planar2', [300.0, 300.0], [0.05, 0.02])
        """
        links = overrides.pop("links", None)
        name = str(robot)
        low = name.lower()
        if low in BUILTIN_ROBOTS:
            table = _builtin_table()[low]
            if low == "planar2":
                links = links or Planar2Links()
            else:
                links = links or URDFLinks(robot_data_dir() / table["urdf"])
            values = {k: v for k, v in table.items() if k in PER_JOINT_OPTIONS}
            return cls._assemble(links, values, overrides, name=low)
        path = Path(name)
        if path.suffix.lower() == ".toml":
            return cls.from_toml(path, **overrides)
        if path.suffix.lower() == ".urdf":
            return cls._assemble(links or URDFLinks(path), {}, overrides, name=path.stem)
        raise InvalidParameterError(
            f"unknown robot {name!r}; use one of the built-ins {', '.join(BUILTIN_ROBOTS)}, "
            "a path to a .urdf file, or a .toml file of per-joint parameters")

    @classmethod
    def from_toml(cls, path: str | Path, **overrides) -> ElasticJointArm:
        """Read an arm from TOML: ``robot = "ur5"`` or ``urdf = "file.urdf"`` plus per-joint keys.

        A relative ``urdf`` path is taken relative to the TOML file. Unknown keys are rejected
        by name; ``overrides`` win over the file.

        Parameters
        ----------
        path : str or Path
            The TOML file: ``robot`` or ``urdf``, optional ``name`` and per-joint keys (as
            the ``overrides`` of :meth:`from_robot`, SI units).
        **overrides
            Per-joint values that replace the file's.

        Returns
        -------
        ElasticJointArm

        Raises
        ------
        InvalidParameterError
            An unreadable or invalid file, both or neither of ``robot``/``urdf``, a value
            out of range.
        UnknownOptionError
            An unknown key (named, with the closest valid one).

        Examples
        --------
        >>> import pathlib
        >>> import tempfile
        >>> import flexjoint as fj
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "arm.toml"
        >>> _ = path.write_text('robot = "planar2"\\nname = "soft"\\nK = [150.0, 80.0]\\n')
        >>> arm = fj.ElasticJointArm.from_toml(path)
        >>> arm.name, arm.K.tolist()
        ('soft', [150.0, 80.0])
        """
        from flexjoint.models.links import read_text_file

        p = Path(path)
        text = read_text_file(p, f"arm file {str(p)!r}")
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise InvalidParameterError(f"arm file {str(p)!r} is not valid TOML: {exc}") from None
        reject_unknown(data, ("robot", "urdf", "name", *PER_JOINT_OPTIONS),
                       context=f"arm file {str(p)!r}")
        if ("robot" in data) == ("urdf" in data):
            raise InvalidParameterError(
                f"arm file {str(p)!r} must set exactly one of robot = \"planar2|ur5|panda\" or "
                "urdf = \"path.urdf\"")
        for key in ("robot", "urdf", "name"):
            if key in data and not isinstance(data[key], str):
                raise InvalidParameterError(
                    f"arm file {str(p)!r}: {key} must be a string, got {data[key]!r}")
        if "robot" in data and data["robot"].lower() not in BUILTIN_ROBOTS:
            # a TOML naming a TOML (itself, or a cycle) would recurse without end
            raise InvalidParameterError(
                f"arm file {str(p)!r}: robot = {data['robot']!r} is not a built-in robot "
                f"({', '.join(BUILTIN_ROBOTS)}); for a URDF write urdf = \"path.urdf\" (an arm "
                "file cannot name another arm file)")
        values = {k: v for k, v in data.items() if k in PER_JOINT_OPTIONS}
        values.update(overrides)
        name = data.get("name")
        if "robot" in data:
            arm = cls.from_robot(str(data["robot"]), **values)
        else:
            urdf = Path(str(data["urdf"]))
            if not urdf.is_absolute():
                urdf = p.parent / urdf
            arm = cls._assemble(URDFLinks(urdf), {}, values, name=urdf.stem)
        return arm.replace(name=str(name)) if name else arm

    @classmethod
    def _assemble(cls, links, defaults: dict, overrides: dict, *, name: str) -> ElasticJointArm:
        try:
            reject_unknown(overrides, PER_JOINT_OPTIONS, context=f"options of robot {name!r}")
        except UnknownOptionError:
            raise
        n = int(links.n_joints)
        values = dict(defaults)
        values.update({k: v for k, v in overrides.items() if v is not None})
        if "B" in overrides and overrides["B"] is not None:
            values.pop("motor_inertia", None)
        elif "motor_inertia" in overrides or "gear_ratio" in overrides:
            values.pop("B", None)
        kw: dict[str, Any] = {}
        for key in ("K", "D", "D_l", "F_m", "torque_limit", "gear_ratio"):
            if key in values:
                kw[key] = _per_joint(key, values[key], n, positive=key in ("K", "gear_ratio",
                                                                            "torque_limit"),
                                     allow_inf=key == "torque_limit",
                                     context=f"for robot {name!r}")
        if "B" in values:
            kw["B"] = _per_joint("B", values["B"], n, positive=True,
                                 context=f"for robot {name!r}")
        elif "motor_inertia" in values:
            jm = _per_joint("motor_inertia", values["motor_inertia"], n, positive=True,
                            context=f"for robot {name!r}")
            ratio = kw.get("gear_ratio", np.ones(n))
            kw["B"] = ratio**2 * jm
        missing = [k for k in ("K", "B") if k not in kw]
        if missing:
            raise InvalidParameterError(
                f"robot {name!r} needs per-joint {' and '.join(missing)} ({n} joints): pass "
                "K=... and B=... (or gear_ratio=... and motor_inertia=...), e.g. --stiffness/"
                "--motor-inertia on the command line or a TOML file (docs/arms.md)")
        return cls(links, name=name, **kw)


def perturbed_arm(arm: ElasticJointArm, *, stiffness_scale: float = 1.0,
                  payload_scale: float = 1.0) -> ElasticJointArm:
    """The arm with its joint stiffness and/or its payload scaled (robustness checks).

    Parameters
    ----------
    arm : ElasticJointArm
        The nominal arm.
    stiffness_scale : float
        Factor on every joint stiffness ``K`` [-], > 0 (0.8 / 1.2 = the ±20 % band).
    payload_scale : float
        Factor on the last link's mass and inertia [-], > 0 (1.5 = +50 %): the link model's
        ``with_payload_scale`` (closed form for ``Planar2Links``/``SingleLink``, the last
        pinocchio body for ``URDFLinks``).

    Returns
    -------
    ElasticJointArm
        A new arm named ``"<name>[K×s, payload×p]"`` (the input is unchanged; with both
        scales 1 the arm itself is returned).

    Raises
    ------
    InvalidParameterError
        A scale that is not finite and > 0.

    Examples
    --------
    >>> import flexjoint as fj
    >>> arm = fj.ElasticJointArm.from_robot("planar2")
    >>> soft = fj.perturbed_arm(arm, stiffness_scale=0.8)
    >>> soft.name, soft.K.tolist()                    # K [N·m/rad] per joint
    ('planar2[K×0.8]', [160.0, 80.0])
    """
    from flexjoint.errors import check_positive

    ks = check_positive("stiffness_scale", stiffness_scale)
    ps = check_positive("payload_scale", payload_scale)
    if ks == 1.0 and ps == 1.0:
        return arm
    links = arm.links
    if ps != 1.0:
        scale = getattr(links, "with_payload_scale", None)
        if scale is None:
            raise InvalidParameterError(
                f"links of type {type(links).__name__} cannot scale a payload (no "
                "with_payload_scale method); use Planar2Links, SingleLink or URDFLinks")
        links = scale(ps)
    tags = [t for t, v in ((f"K×{ks:g}", ks), (f"payload×{ps:g}", ps)) if v != 1.0]
    return arm.replace(links=links, K=arm.K * ks, name=f"{arm.name}[{', '.join(tags)}]")


_ASSUMED_WORDS = {"K": "joint stiffness K", "motor_inertia": "rotor inertia (B = N² J_m)"}


def assumed_parameters(robot: str, overridden=()) -> list[str]:
    """The shipped robot's parameters that are assumptions, not datasheet values (the
    ``assumed`` key of ``robots.toml``: UR5 and panda ``K`` and ``motor_inertia``), minus
    those in ``overridden`` (``"K"``; ``"B"`` or ``"motor_inertia"`` for the inertia)."""
    table = _builtin_table().get(str(robot).lower().split("[")[0])
    if not table:
        return []
    done = set(overridden)
    if "B" in done:
        done.add("motor_inertia")
    return [k for k in table.get("assumed", ()) if k not in done]


def assumption_note(robot: str, overridden=()) -> str | None:
    """One sentence for every printed result of a robot with assumed parameters, or ``None``."""
    keys = assumed_parameters(robot, overridden)
    if not keys:
        return None
    what = " and ".join(_ASSUMED_WORDS.get(k, k) for k in keys)
    name = str(robot).lower().split("[")[0]
    verb = "are assumed values" if len(keys) > 1 else "is an assumed value"
    return (f"{name}'s {what} {verb}, not from a datasheet or an identification "
            "of the robot (docs/arms.md); the results depend on these values: pass "
            "--stiffness / --motor-inertia (or a TOML file) with your arm's values")


def joint_limits(arm) -> tuple[np.ndarray, np.ndarray] | None:
    """``(lower, upper)`` position limits [rad] of the arm's joints, or ``None`` (no limits:
    the closed-form links). URDF ``continuous`` joints have ±1e3 rad."""
    lo = getattr(arm.links, "lower_limits", None)
    hi = getattr(arm.links, "upper_limits", None)
    if lo is None or hi is None:
        return None
    return np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)


def check_joint_limits(arm, q, *, name: str = "q", degrees: bool = False,
                       hint: str = "pass a pose inside them") -> None:
    """Raise :class:`InvalidParameterError` if a link angle of ``q`` [rad] is outside the
    arm's joint limits (URDF ``<limit lower upper>``); the message names the joint, the
    value and the limits (in degrees if ``degrees``), and ends with ``hint``."""
    lim = joint_limits(arm)
    if lim is None:
        return
    q = np.asarray(q, dtype=float).reshape(-1)
    lo, hi = lim
    tol = 1e-9
    bad = np.flatnonzero((q < lo - tol) | (q > hi + tol))
    if bad.size == 0:
        return
    j = int(bad[0])
    names = getattr(arm.links, "joint_names", None)
    label = f"joint {j + 1}" + (f" ({names[j]})" if names else "")
    conv, unit = (math.degrees, "deg") if degrees else (float, "rad")
    raise InvalidParameterError(
        f"{name}[{j + 1}] = {conv(q[j]):.6g} {unit} is outside {label}'s limits "
        f"[{conv(lo[j]):.6g}, {conv(hi[j]):.6g}] {unit}; {hint}")


def _builtin_table() -> dict[str, dict[str, Any]]:
    with open(robot_data_dir() / "robots.toml", "rb") as fh:
        return tomllib.load(fh)
