"""Rigid link dynamics of an n-joint arm behind one interface (:class:`LinkDynamics`).

The link side of Spong's reduced elastic-joint model is the rigid-body equation

    M(q) q̈ + c(q, q̇) + g(q) = τ_l ,

with the joint-space mass matrix ``M`` [kg·m²], the Coriolis/centrifugal vector ``c``
(quadratic in q̇) [N·m] and the gravity vector ``g`` [N·m]. Three implementations:

* :class:`Planar2Links` -- two revolute joints in a vertical plane, closed-form ``M, c, g``
  (no extra dependency; the compiled fast path in :mod:`flexjoint._compiled.arm` uses the
  same formulas);
* :class:`SingleLink` -- one link with ``M = J_l``, ``g = Mgl sin q``: the link of the paper's
  single flexible joint (eq. 2), used for the n = 1 identity;
* :class:`URDFLinks` -- any serial URDF through pinocchio (``crba``/``rnea``/``aba`` and the
  RNEA derivatives), optional extra ``pip install "flexjoint[arm]"``.

Arrays: joint vectors ``(..., n)``, matrices ``(..., n, n)``, SI units, radians.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from flexjoint.errors import (
    FlexjointError,
    InvalidParameterError,
    check_positive,
    check_real,
    suggest_keywords,
)

__all__ = [
    "LinkDynamics",
    "Planar2Links",
    "SingleLink",
    "URDFLinks",
    "MissingDependencyError",
    "require_pinocchio",
    "jet_mul",
    "jet_sin_cos",
]

#: standard gravity used by every built-in model [m/s²]
G0 = 9.81


class MissingDependencyError(FlexjointError, ImportError):
    """An optional dependency is not installed (the message names the install command)."""


def require_pinocchio():
    """Import pinocchio or raise :class:`MissingDependencyError` with the install command."""
    try:
        import pinocchio
    except ImportError as exc:  # pragma: no cover - pinocchio is installed in CI
        raise MissingDependencyError(
            "URDF arms need pinocchio, which is not installed; install it with "
            "pip install \"flexjoint[arm]\"") from exc
    return pinocchio


@runtime_checkable
class LinkDynamics(Protocol):
    """Rigid link dynamics ``M(q) q̈ + c(q, q̇) + g(q) = τ`` of an n-joint arm.

    Every method broadcasts over leading batch axes: ``q``, ``qd``, ``tau`` are
    ``(..., n)``; matrices are ``(..., n, n)``.
    """

    n_joints: int

    def mass_matrix(self, q) -> np.ndarray:
        """``M(q)`` [kg·m²], shape ``(..., n, n)``, symmetric positive definite."""
        ...

    def bias(self, q, qd) -> np.ndarray:
        """Coriolis/centrifugal torques ``c(q, q̇)`` [N·m] (no gravity), ``(..., n)``."""
        ...

    def gravity(self, q) -> np.ndarray:
        """Gravity torques ``g(q)`` [N·m], ``(..., n)``."""
        ...

    def acceleration(self, q, qd, tau) -> np.ndarray:
        """Forward dynamics ``q̈ = M⁻¹(τ − c − g)`` [rad/s²], ``(..., n)``."""
        ...

    def gravity_jacobian(self, q) -> np.ndarray:
        """``∂g/∂q`` [N·m/rad], ``(..., n, n)`` (symmetric: the Hessian of the potential)."""
        ...

    def inverse_dynamics_derivatives(self, qs) -> np.ndarray:
        """``τ = M q̈ + c + g`` and its first two time derivatives along a path.

        ``qs`` has shape ``(5, ..., n)``: ``q, q̇, q̈, q⃛, q⁗``. Returns ``(3, ..., n)``:
        ``τ, τ̇, τ̈`` [N·m, N·m/s, N·m/s²].
        """
        ...


def _as_joint_array(name: str, value, n: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0 or arr.shape[-1] != n:
        raise InvalidParameterError(
            f"{name} must have a trailing axis of length {n} (one value per joint), got shape "
            f"{arr.shape}")
    return arr


# -------------------------------------------------------------------- truncated Taylor jets
def jet_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Product of two truncated Taylor series (normalised coefficients along axis 0)."""
    n = min(a.shape[0], b.shape[0])
    out = np.zeros((n, *np.broadcast_shapes(a.shape[1:], b.shape[1:])))
    for k in range(n):
        for j in range(k + 1):
            out[k] += a[j] * b[k - j]
    return out


def jet_sin_cos(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Taylor series of ``sin a(t)`` and ``cos a(t)`` from that of ``a`` (normalised coefficients).

    Recurrence (from ``s' = c a'``, ``c' = −s a'``): ``k s_k = Σ_{j=1..k} j a_j c_{k−j}``,
    ``k c_k = −Σ j a_j s_{k−j}``.
    """
    n = a.shape[0]
    s = np.zeros_like(a)
    c = np.zeros_like(a)
    s[0] = np.sin(a[0])
    c[0] = np.cos(a[0])
    for k in range(1, n):
        acc_s = np.zeros_like(a[0])
        acc_c = np.zeros_like(a[0])
        for j in range(1, k + 1):
            acc_s = acc_s + j * a[j] * c[k - j]
            acc_c = acc_c - j * a[j] * s[k - j]
        s[k] = acc_s / k
        c[k] = acc_c / k
    return s, c


_FACT = np.array([math.factorial(k) for k in range(8)], dtype=float)


def _to_jets(qs: np.ndarray, order: int):
    """From derivatives ``qs`` (≥ order+3 rows) the normalised jets of q, q̇, q̈ (order+1 terms)."""
    m = order + 1
    f = _FACT[:m].reshape((m,) + (1,) * (qs.ndim - 1))
    jq = qs[0:m] / f
    jv = qs[1:m + 1] / f
    ja = qs[2:m + 2] / f
    return jq, jv, ja


def _from_jet(j: np.ndarray) -> np.ndarray:
    m = j.shape[0]
    return j * _FACT[:m].reshape((m,) + (1,) * (j.ndim - 1))


def _check_qs(qs, n: int) -> np.ndarray:
    qs = np.asarray(qs, dtype=float)
    if qs.ndim < 2 or qs.shape[0] < 5 or qs.shape[-1] != n:
        raise InvalidParameterError(
            f"qs must have shape (5, ..., {n}) = (q, q', q'', q''', q'''') per joint, got shape "
            f"{qs.shape}")
    return qs


class _ClosedFormMixin:
    """Shared helpers of the closed-form (numpy) link models."""

    n_joints: int

    def acceleration(self, q, qd, tau):
        """Forward dynamics ``q̈ = M⁻¹(τ − c − g)`` [rad/s²].

        Parameters
        ----------
        q : array_like
            Joint angles [rad], shape ``(..., n)``.
        qd : array_like
            Joint velocities [rad/s], shape ``(..., n)``.
        tau : array_like
            Joint torques [N·m], shape ``(..., n)``.

        Returns
        -------
        numpy.ndarray
            Shape ``(..., n)``.
        """
        q = _as_joint_array("q", q, self.n_joints)
        qd = _as_joint_array("qd", qd, self.n_joints)
        tau = _as_joint_array("tau", tau, self.n_joints)
        rhs = tau - self.bias(q, qd) - self.gravity(q)
        M = self.mass_matrix(q)
        M, rhs = np.broadcast_arrays(M, rhs[..., None])
        return np.linalg.solve(M, rhs)[..., 0]

    def inverse_dynamics(self, q, qd, qdd):
        """``τ = M(q) q̈ + c(q, q̇) + g(q)`` [N·m], ``(..., n)``.

        Parameters
        ----------
        q : array_like
            Joint angles [rad], shape ``(..., n)``.
        qd : array_like
            Joint velocities [rad/s], shape ``(..., n)``.
        qdd : array_like
            Joint accelerations [rad/s²], shape ``(..., n)``.

        Returns
        -------
        numpy.ndarray
            Shape ``(..., n)``.
        """
        q = _as_joint_array("q", q, self.n_joints)
        M = self.mass_matrix(q)
        return (np.einsum("...ij,...j->...i", M, qdd) + self.bias(q, qd) + self.gravity(q))


# --------------------------------------------------------------------------------- planar2
@suggest_keywords
@dataclass(frozen=True)
class Planar2Links(_ClosedFormMixin):
    """Two revolute joints in a vertical plane, closed-form dynamics (issue 11's ``planar2``).

    Gravity ``g0`` along −y; ``q1`` is measured from the +x axis, ``q2`` relative to link 1;
    both links are uniform slender rods with the centre of mass at mid-length
    (``lc_i = l_i/2``) and inertia ``m_i l_i²/12`` about it. Defaults: masses
    ``(2.0, 1.0)`` kg, lengths ``(0.5, 0.4)`` m, ``g0 = 9.81`` m/s².

    With ``h = m2 l1 lc2``::

        M11 = I1 + m1 lc1² + I2 + m2 (l1² + lc2² + 2 l1 lc2 cos q2)
        M12 = I2 + m2 (lc2² + l1 lc2 cos q2),   M22 = I2 + m2 lc2²
        c1 = −h sin q2 (2 q̇1 q̇2 + q̇2²),          c2 = h sin q2 q̇1²
        g1 = (m1 lc1 + m2 l1) g0 cos q1 + m2 lc2 g0 cos(q1 + q2),  g2 = m2 lc2 g0 cos(q1 + q2)

    Parameters
    ----------
    m1, m2 : float
        Link masses [kg], > 0.
    l1, l2 : float
        Link lengths [m], > 0.
    g0 : float
        Gravitational acceleration [m/s²], >= 0.

    Raises
    ------
    InvalidParameterError
        A mass or length that is not > 0, or ``g0 < 0``.

    Examples
    --------
    >>> import flexjoint as fj
    >>> links = fj.Planar2Links()                     # 2 kg / 1 kg, 0.5 m / 0.4 m
    >>> links.n_joints, links.gravity([0.0, 0.0]).round(4).tolist()   # g(0) [N·m]
    (2, [11.772, 1.962])
    """

    m1: float = 2.0
    m2: float = 1.0
    l1: float = 0.5
    l2: float = 0.4
    g0: float = G0

    n_joints = 2

    def __post_init__(self) -> None:
        for name, unit in (("m1", "kg"), ("m2", "kg"), ("l1", "m"), ("l2", "m")):
            object.__setattr__(self, name, check_positive(f"Planar2Links.{name}",
                                                          getattr(self, name), unit=unit))
        g0 = check_real("Planar2Links.g0", self.g0)
        if g0 < 0.0:
            raise InvalidParameterError(f"Planar2Links.g0 must be >= 0 m/s², got {g0!r}")
        object.__setattr__(self, "g0", g0)

    # derived constants -------------------------------------------------------------------
    @property
    def constants(self) -> dict[str, float]:
        """``a1 = I1 + m1 lc1² + I2 + m2(l1² + lc2²)``, ``a2 = I2 + m2 lc2²``, ``h = m2 l1 lc2``,
        ``b1 = (m1 lc1 + m2 l1) g0``, ``b2 = m2 lc2 g0``."""
        lc1, lc2 = self.l1 / 2.0, self.l2 / 2.0
        i1, i2 = self.m1 * self.l1**2 / 12.0, self.m2 * self.l2**2 / 12.0
        a2 = i2 + self.m2 * lc2**2
        return {
            "a1": i1 + self.m1 * lc1**2 + a2 + self.m2 * self.l1**2,
            "a2": a2,
            "h": self.m2 * self.l1 * lc2,
            "b1": (self.m1 * lc1 + self.m2 * self.l1) * self.g0,
            "b2": self.m2 * lc2 * self.g0,
        }

    def packed(self) -> np.ndarray:
        """``(a1, a2, h, b1, b2)`` for the compiled kernels.

        Returns
        -------
        numpy.ndarray
            Shape ``(5,)``: ``a1, a2, h`` [kg·m²] and ``b1, b2`` [N·m] (see ``constants``).

        Examples
        --------
        >>> import flexjoint as fj
        >>> fj.Planar2Links().packed().round(4).tolist()
        [0.47, 0.0533, 0.1, 9.81, 1.962]
        """
        c = self.constants
        return np.array([c["a1"], c["a2"], c["h"], c["b1"], c["b2"]])

    def mass_matrix(self, q):
        """``M(q)`` [kg·m²], symmetric positive definite.

        Parameters
        ----------
        q : array_like
            Link angles [rad], shape ``(..., 2)``.

        Returns
        -------
        numpy.ndarray
            Shape ``(..., 2, 2)``.

        Examples
        --------
        >>> import flexjoint as fj
        >>> fj.Planar2Links().mass_matrix([0.3, 0.5]).round(4).tolist()
        [[0.6455, 0.1411], [0.1411, 0.0533]]
        """
        q = _as_joint_array("q", q, 2)
        k = self.constants
        c2 = np.cos(q[..., 1])
        M = np.empty(q.shape[:-1] + (2, 2))
        M[..., 0, 0] = k["a1"] + 2.0 * k["h"] * c2
        M[..., 0, 1] = M[..., 1, 0] = k["a2"] + k["h"] * c2
        M[..., 1, 1] = k["a2"]
        return M

    def bias(self, q, qd):
        """Coriolis/centrifugal torques ``c(q, q̇)`` [N·m] (no gravity).

        Parameters
        ----------
        q : array_like
            Link angles [rad], shape ``(..., 2)``.
        qd : array_like
            Link velocities [rad/s], shape ``(..., 2)`` (broadcast against ``q``).

        Returns
        -------
        numpy.ndarray
            Shape ``(..., 2)``.

        Examples
        --------
        >>> import flexjoint as fj
        >>> fj.Planar2Links().bias([0.3, 0.5], [1.0, -0.5]).round(4).tolist()
        [0.036, 0.0479]
        """
        q = _as_joint_array("q", q, 2)
        qd = _as_joint_array("qd", qd, 2)
        hs = self.constants["h"] * np.sin(q[..., 1])
        out = np.empty(np.broadcast_shapes(q.shape, qd.shape))
        out[..., 0] = -hs * (2.0 * qd[..., 0] * qd[..., 1] + qd[..., 1] ** 2)
        out[..., 1] = hs * qd[..., 0] ** 2
        return out

    def gravity(self, q):
        """Gravity torques ``g(q)`` [N·m].

        Parameters
        ----------
        q : array_like
            Link angles [rad], shape ``(..., 2)``.

        Returns
        -------
        numpy.ndarray
            Shape ``(..., 2)``.

        Examples
        --------
        >>> import flexjoint as fj
        >>> fj.Planar2Links().gravity([0.3, 0.5]).round(4).tolist()
        [10.7388, 1.3669]
        """
        q = _as_joint_array("q", q, 2)
        k = self.constants
        c12 = np.cos(q[..., 0] + q[..., 1])
        out = np.empty(q.shape)
        out[..., 0] = k["b1"] * np.cos(q[..., 0]) + k["b2"] * c12
        out[..., 1] = k["b2"] * c12
        return out

    def gravity_jacobian(self, q):
        """``∂g/∂q`` [N·m/rad] (symmetric: the Hessian of the potential).

        Parameters
        ----------
        q : array_like
            Link angles [rad], shape ``(..., 2)``.

        Returns
        -------
        numpy.ndarray
            Shape ``(..., 2, 2)``.

        Examples
        --------
        >>> import flexjoint as fj
        >>> fj.Planar2Links().gravity_jacobian([0.3, 0.5]).round(4).tolist()
        [[-4.3065, -1.4075], [-1.4075, -1.4075]]
        """
        q = _as_joint_array("q", q, 2)
        k = self.constants
        s12 = np.sin(q[..., 0] + q[..., 1])
        G = np.empty(q.shape[:-1] + (2, 2))
        G[..., 0, 0] = -k["b1"] * np.sin(q[..., 0]) - k["b2"] * s12
        G[..., 0, 1] = G[..., 1, 0] = G[..., 1, 1] = -k["b2"] * s12
        return G

    def inverse_dynamics_derivatives(self, qs):
        """``τ = M q̈ + c + g`` and its first two time derivatives along a path.

        Closed form by truncated Taylor-series (jet) arithmetic of the formulas above.

        Parameters
        ----------
        qs : array_like
            ``q, q̇, q̈, q⃛, q⁗`` [rad, rad/s, ..., rad/s⁴], shape ``(5, ..., 2)``.

        Returns
        -------
        numpy.ndarray
            ``τ, τ̇, τ̈`` [N·m, N·m/s, N·m/s²], shape ``(3, ..., 2)``.

        Examples
        --------
        >>> import numpy as np
        >>> import flexjoint as fj
        >>> qs = np.zeros((5, 2))
        >>> qs[0], qs[1] = [0.3, 0.5], [1.0, -0.5]
        >>> fj.Planar2Links().inverse_dynamics_derivatives(qs).round(4).tolist()
        [[10.7747, 1.4149], [-3.6357, -0.7476], [-9.7226, -0.3537]]
        """
        qs = _check_qs(qs, 2)
        k = self.constants
        jq, jv, ja = _to_jets(qs, 2)
        s2, c2 = jet_sin_cos(jq[..., 1])
        _, c1 = jet_sin_cos(jq[..., 0])
        _, c12 = jet_sin_cos(jq[..., 0] + jq[..., 1])
        m11 = k["a1"] + 2.0 * k["h"] * c2
        m11[1:] -= k["a1"]  # the constant only enters the 0th coefficient
        m12 = k["h"] * c2
        m12[0] += k["a2"]
        a1, a2 = ja[..., 0], ja[..., 1]
        v1, v2 = jv[..., 0], jv[..., 1]
        hs = k["h"] * s2
        tau1 = (jet_mul(m11, a1) + jet_mul(m12, a2)
                - jet_mul(hs, 2.0 * jet_mul(v1, v2) + jet_mul(v2, v2))
                + k["b1"] * c1 + k["b2"] * c12)
        tau2 = (jet_mul(m12, a1) + k["a2"] * a2 + jet_mul(hs, jet_mul(v1, v1)) + k["b2"] * c12)
        return _from_jet(np.stack([tau1, tau2], axis=-1))

    def gravity_derivatives(self, qs):
        """``g(q(t))`` and its first two time derivatives from ``qs = (q, q̇, q̈)`` (closed form).

        Parameters
        ----------
        qs : array_like
            ``q, q̇, q̈`` [rad, rad/s, rad/s²], shape ``(3, ..., 2)``.

        Returns
        -------
        numpy.ndarray
            ``g, ġ, g̈`` [N·m, N·m/s, N·m/s²], shape ``(3, ..., 2)``.

        Examples
        --------
        >>> import flexjoint as fj
        >>> qs = [[0.3, 0.5], [1.0, -0.5], [0.0, 0.0]]
        >>> fj.Planar2Links().gravity_derivatives(qs).round(4).tolist()
        [[10.7388, 1.3669], [-3.6028, -0.7037], [-9.7136, -0.3417]]
        """
        qs = np.asarray(qs, dtype=float)
        k = self.constants
        f = _FACT[:3].reshape((3,) + (1,) * (qs.ndim - 1))
        jq = qs[:3] / f
        _, c1 = jet_sin_cos(jq[..., 0])
        _, c12 = jet_sin_cos(jq[..., 0] + jq[..., 1])
        return _from_jet(np.stack([k["b1"] * c1 + k["b2"] * c12, k["b2"] * c12], axis=-1))

    def with_payload_scale(self, scale: float) -> Planar2Links:
        """The same arm with the last link's mass (and so its inertia ``m2 l2²/12``) scaled.

        Parameters
        ----------
        scale : float
            Factor on ``m2`` [-], > 0 (1.5 = +50 % payload).

        Returns
        -------
        Planar2Links
            A new arm; ``self`` is unchanged.

        Examples
        --------
        >>> import flexjoint as fj
        >>> fj.Planar2Links().with_payload_scale(1.5).m2
        1.5
        """
        s = check_positive("payload scale", scale)
        return Planar2Links(m1=self.m1, m2=self.m2 * s, l1=self.l1, l2=self.l2, g0=self.g0)

    def to_urdf(self, name: str = "planar2") -> str:
        """A URDF text of the same arm (joints about −y in the x-z plane, gravity along −z).

        Rotating about ``(0, −1, 0)`` takes +x to ``(cos q, 0, sin q)``: the vertical plane of
        the closed form with y renamed z, so pinocchio/MuJoCo's default gravity (−z) applies.

        Parameters
        ----------
        name : str
            The ``<robot name=...>`` of the URDF.

        Returns
        -------
        str
            The URDF (XML) text: a base link, two links and two revolute joints.

        Examples
        --------
        >>> import flexjoint as fj
        >>> text = fj.Planar2Links().to_urdf(name="demo")
        >>> text.splitlines()[1], text.count('type="revolute"')
        ('<robot name="demo">', 2)
        """
        return planar2_urdf(self.m1, self.m2, self.l1, self.l2, name=name)


def planar2_urdf(m1: float, m2: float, l1: float, l2: float, *, name: str = "planar2") -> str:
    """URDF text of :class:`Planar2Links` with these numbers (see :meth:`Planar2Links.to_urdf`)."""

    def link(i, m, length):
        ixx = m * length**2 / 12.0
        return (f'  <link name="link{i}">\n'
                f'    <inertial>\n      <origin xyz="{length / 2!r} 0 0" rpy="0 0 0"/>\n'
                f'      <mass value="{m!r}"/>\n'
                f'      <inertia ixx="1e-9" ixy="0" ixz="0" iyy="{ixx!r}" iyz="0" '
                f'izz="{ixx + 1e-9!r}"/>\n'
                f'    </inertial>\n  </link>\n')

    return (
        f'<?xml version="1.0"?>\n<robot name="{name}">\n'
        '  <link name="base"/>\n'
        + link(1, m1, l1) + link(2, m2, l2)
        + '  <joint name="joint1" type="revolute">\n    <parent link="base"/>\n'
          '    <child link="link1"/>\n    <origin xyz="0 0 0" rpy="0 0 0"/>\n'
          '    <axis xyz="0 -1 0"/>\n'
          '    <limit lower="-6.2832" upper="6.2832" effort="100" velocity="10"/>\n'
          '  </joint>\n'
        + f'  <joint name="joint2" type="revolute">\n    <parent link="link1"/>\n'
          f'    <child link="link2"/>\n    <origin xyz="{l1!r} 0 0" rpy="0 0 0"/>\n'
          '    <axis xyz="0 -1 0"/>\n'
          '    <limit lower="-6.2832" upper="6.2832" effort="100" velocity="10"/>\n'
          '  </joint>\n</robot>\n')


# ----------------------------------------------------------------------------- single link
@suggest_keywords
@dataclass(frozen=True)
class SingleLink(_ClosedFormMixin):
    """One link: ``M = J_l``, ``c = 0``, ``g = Mgl sin q`` (the link of eq. 2).

    Parameters
    ----------
    J_l : float
        Link inertia [kg·m²], > 0.
    Mgl : float
        Gravity torque amplitude [N·m], >= 0.

    Raises
    ------
    InvalidParameterError
        ``J_l`` not > 0 or ``Mgl < 0``.

    Examples
    --------
    >>> import flexjoint as fj
    >>> link = fj.SingleLink(J_l=8.0, Mgl=10.0)       # the link of section 4.1
    >>> link.n_joints, link.mass_matrix([0.0]).tolist()
    (1, [[8.0]])
    """

    J_l: float = 8.0
    Mgl: float = 10.0

    n_joints = 1

    def __post_init__(self) -> None:
        object.__setattr__(self, "J_l", check_positive("SingleLink.J_l", self.J_l,
                                                       unit="kg·m²"))
        mgl = check_real("SingleLink.Mgl", self.Mgl)
        if mgl < 0.0:
            raise InvalidParameterError(f"SingleLink.Mgl must be >= 0 N·m, got {mgl!r}")
        object.__setattr__(self, "Mgl", mgl)

    @classmethod
    def from_params(cls, params) -> SingleLink:
        """The link of a :class:`~flexjoint.models.params.JointParams`.

        Parameters
        ----------
        params : JointParams
            The joint whose ``J_l`` [kg·m²] and ``Mgl`` [N·m] are taken.

        Returns
        -------
        SingleLink

        Examples
        --------
        >>> import flexjoint as fj
        >>> fj.SingleLink.from_params(fj.JointParams(K=100.0, J_m=1.0, J_l=8.0, Mgl=10.0))
        SingleLink(J_l=8.0, Mgl=10.0)
        """
        return cls(J_l=params.J_l, Mgl=params.Mgl)

    def with_payload_scale(self, scale: float) -> SingleLink:
        """The link with its mass scaled: ``J_l`` and ``Mgl`` times ``scale`` (> 0).

        Parameters
        ----------
        scale : float
            Factor on the link's mass [-], > 0.

        Returns
        -------
        SingleLink
            A new link; ``self`` is unchanged.

        Examples
        --------
        >>> import flexjoint as fj
        >>> fj.SingleLink(J_l=8.0, Mgl=10.0).with_payload_scale(2.0)
        SingleLink(J_l=16.0, Mgl=20.0)
        """
        s = check_positive("payload scale", scale)
        return SingleLink(J_l=self.J_l * s, Mgl=self.Mgl * s)

    def mass_matrix(self, q):
        """``M = J_l`` [kg·m²] (constant).

        Parameters
        ----------
        q : array_like
            Link angle [rad], shape ``(..., 1)``.

        Returns
        -------
        numpy.ndarray
            Shape ``(..., 1, 1)``.

        Examples
        --------
        >>> import flexjoint as fj
        >>> fj.SingleLink(J_l=8.0, Mgl=10.0).mass_matrix([0.0]).tolist()
        [[8.0]]
        """
        q = _as_joint_array("q", q, 1)
        return np.full(q.shape[:-1] + (1, 1), self.J_l)

    def bias(self, q, qd):
        """Coriolis/centrifugal torque [N·m]: zero for one link.

        Parameters
        ----------
        q : array_like
            Link angle [rad], shape ``(..., 1)``.
        qd : array_like
            Link velocity [rad/s], shape ``(..., 1)``.

        Returns
        -------
        numpy.ndarray
            Zeros of the broadcast shape ``(..., 1)``.

        Examples
        --------
        >>> import flexjoint as fj
        >>> fj.SingleLink().bias([0.1], [1.0]).tolist()
        [0.0]
        """
        q = _as_joint_array("q", q, 1)
        qd = _as_joint_array("qd", qd, 1)
        return np.zeros(np.broadcast_shapes(q.shape, qd.shape))

    def gravity(self, q):
        """Gravity torque ``Mgl sin q`` [N·m].

        Parameters
        ----------
        q : array_like
            Link angle [rad], shape ``(..., 1)``.

        Returns
        -------
        numpy.ndarray
            Shape ``(..., 1)``.

        Examples
        --------
        >>> import math
        >>> import flexjoint as fj
        >>> fj.SingleLink(J_l=8.0, Mgl=10.0).gravity([math.pi / 2]).tolist()
        [10.0]
        """
        q = _as_joint_array("q", q, 1)
        return self.Mgl * np.sin(q)

    def gravity_jacobian(self, q):
        """``∂g/∂q = Mgl cos q`` [N·m/rad].

        Parameters
        ----------
        q : array_like
            Link angle [rad], shape ``(..., 1)``.

        Returns
        -------
        numpy.ndarray
            Shape ``(..., 1, 1)``.

        Examples
        --------
        >>> import flexjoint as fj
        >>> fj.SingleLink(J_l=8.0, Mgl=10.0).gravity_jacobian([0.0]).tolist()
        [[10.0]]
        """
        q = _as_joint_array("q", q, 1)
        return (self.Mgl * np.cos(q))[..., None]

    def gravity_derivatives(self, qs):
        """``g(q(t))`` and its first two time derivatives from ``qs = (q, q̇, q̈)`` (closed form).

        Parameters
        ----------
        qs : array_like
            ``q, q̇, q̈`` [rad, rad/s, rad/s²], shape ``(3, ..., 1)``.

        Returns
        -------
        numpy.ndarray
            ``g, ġ, g̈`` [N·m, N·m/s, N·m/s²], shape ``(3, ..., 1)``.

        Examples
        --------
        >>> import flexjoint as fj
        >>> fj.SingleLink(J_l=8.0, Mgl=10.0).gravity_derivatives([[0.0], [1.0], [0.0]]).tolist()
        [[0.0], [10.0], [0.0]]
        """
        qs = np.asarray(qs, dtype=float)
        f = _FACT[:3].reshape((3,) + (1,) * (qs.ndim - 1))
        s, _c = jet_sin_cos(qs[:3] / f)
        return _from_jet(self.Mgl * s)

    def inverse_dynamics_derivatives(self, qs):
        """``τ = J_l q̈ + Mgl sin q`` and its first two time derivatives along a path.

        Parameters
        ----------
        qs : array_like
            ``q, q̇, q̈, q⃛, q⁗`` [rad, rad/s, ..., rad/s⁴], shape ``(5, ..., 1)``.

        Returns
        -------
        numpy.ndarray
            ``τ, τ̇, τ̈`` [N·m, N·m/s, N·m/s²], shape ``(3, ..., 1)``.

        Examples
        --------
        >>> import flexjoint as fj
        >>> qs = [[0.0], [1.0], [0.5], [0.0], [0.0]]
        >>> fj.SingleLink(J_l=8.0, Mgl=10.0).inverse_dynamics_derivatives(qs).tolist()
        [[4.0], [10.0], [5.0]]
        """
        qs = _check_qs(qs, 1)
        jq, _jv, ja = _to_jets(qs, 2)
        s, _c = jet_sin_cos(jq)
        return _from_jet(self.J_l * ja + self.Mgl * s)


# ------------------------------------------------------------------------------------ URDF
_SUPPORTED_JOINTS = ("revolute", "continuous")


def _urdf_error(path, message: str) -> InvalidParameterError:
    return InvalidParameterError(f"URDF {str(path)!r}: {message}")


def read_text_file(path, what: str) -> str:
    """The UTF-8 text of a regular file, or a one-line :class:`InvalidParameterError`.

    ``what`` names the file in the message (e.g. ``"URDF 'x.urdf'"``). A FIFO, device or
    folder is refused before it is opened (reading a FIFO would block forever); bytes that
    are not UTF-8 are reported with their position.
    """
    p = Path(path)
    try:
        if not p.exists():
            raise InvalidParameterError(f"{what}: file not found; pass an existing file")
        if not p.is_file():
            kind = "a folder" if p.is_dir() else "not a regular file (a FIFO, socket or device)"
            raise InvalidParameterError(f"{what} is {kind}; pass a regular file")
        data = p.read_bytes()
    except OSError as exc:
        raise InvalidParameterError(f"{what} cannot be read ({exc.strerror or exc})") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InvalidParameterError(
            f"{what} is not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start}); "
            "save it as UTF-8") from None


def _finite_numbers(text, count: int):
    """``count`` finite floats from a space-separated attribute, or ``None``."""
    try:
        vals = [float(v) for v in str(text).split()]
    except ValueError:
        return None
    if len(vals) != count or not all(math.isfinite(v) for v in vals):
        return None
    return vals


def load_urdf_text(path) -> tuple[str, list[str]]:
    """Read and check a URDF; return ``(text, actuated joint names)`` ready for pinocchio/MuJoCo.

    The text has ``<visual>``/``<collision>`` removed (kinematics and inertials only, so mesh
    files are never needed) and ``continuous`` joints turned into ``revolute`` joints with
    wide limits (one angle coordinate each, as the Spong model needs). Errors name the file
    and the element.
    """
    p = Path(path)
    raw = read_text_file(p, f"URDF {str(p)!r}")
    try:
        root = ET.fromstring(raw)
    except ET.ParseError as exc:
        line, col = exc.position
        raise _urdf_error(p, f"is not well-formed XML at line {line}, column {col} ({exc}); "
                             "fix the element there") from None
    if root.tag != "robot":
        raise _urdf_error(p, f"root element is <{root.tag}>, expected <robot>")
    links = {}
    for el in root.iter("link"):
        name = el.get("name")
        if not name:
            raise _urdf_error(p, "a <link> element has no name attribute")
        links[name] = el
        for tag in ("visual", "collision"):
            for child in list(el.findall(tag)):
                el.remove(child)
        inertial = el.find("inertial")
        if inertial is not None:
            mass = inertial.find("mass")
            try:
                m = float(mass.get("value")) if mass is not None else float("nan")
            except (TypeError, ValueError):
                m = float("nan")
            if not (m >= 0.0 and math.isfinite(m)):
                raise _urdf_error(p, f"<link name={name!r}>: <inertial> needs <mass value=...> "
                                     ">= 0 kg")
            inertia = inertial.find("inertia")
            if inertia is None:
                raise _urdf_error(p, f"<link name={name!r}>: <inertial> has no <inertia>")
            vals = {}
            for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
                try:
                    vals[key] = float(inertia.get(key, "0"))
                except ValueError:
                    vals[key] = float("nan")
                if not math.isfinite(vals[key]):
                    raise _urdf_error(p, f"<link name={name!r}>: <inertia {key}="
                                         f"{inertia.get(key)!r}> is not a finite number; "
                                         "give a finite value in kg m^2") from None
            tensor = np.array([[vals["ixx"], vals["ixy"], vals["ixz"]],
                               [vals["ixy"], vals["iyy"], vals["iyz"]],
                               [vals["ixz"], vals["iyz"], vals["izz"]]])
            lam = np.linalg.eigvalsh(tensor)
            scale = max(float(np.abs(tensor).max()), 1e-300)
            if lam[0] < -1e-12 * scale:
                raise _urdf_error(p, f"<link name={name!r}>: <inertia> is not positive "
                                     f"semi-definite (principal moment {lam[0]:.3g} kg m^2 < 0); "
                                     "give a physical rotational inertia")
    if not links:
        raise _urdf_error(p, "has no <link> element")
    actuated = []
    for el in root.findall("joint"):
        name = el.get("name")
        jtype = el.get("type")
        if not name:
            raise _urdf_error(p, "a <joint> element has no name attribute")
        for tag in ("parent", "child"):
            sub = el.find(tag)
            if sub is None or sub.get("link") not in links:
                got = None if sub is None else sub.get("link")
                raise _urdf_error(p, f"<joint name={name!r}>: <{tag} link={got!r}> does not "
                                     "name a <link> of the file")
        if jtype == "fixed":
            continue
        if jtype == "prismatic":
            raise _urdf_error(p, f"<joint name={name!r} type='prismatic'>: prismatic joints "
                                 "are not supported (angles are revolute, in degrees on the "
                                 "command line); make it fixed or revolute")
        if jtype not in _SUPPORTED_JOINTS:
            raise _urdf_error(p, f"<joint name={name!r} type={jtype!r}>: only revolute, "
                                 "continuous and fixed joints are supported")
        axis_el = el.find("axis")
        if axis_el is not None:
            axis = _finite_numbers(axis_el.get("xyz", "1 0 0"), 3)
            if axis is None or math.hypot(*axis) < 1e-12:
                raise _urdf_error(p, f"<joint name={name!r}>: <axis xyz="
                                     f"{axis_el.get('xyz')!r}> must be three finite numbers, "
                                     "not all zero; give the rotation axis")
        if jtype == "continuous":
            el.set("type", "revolute")
            lim = el.find("limit")
            if lim is None:
                lim = ET.SubElement(el, "limit")
            lim.set("lower", "-1e3")
            lim.set("upper", "1e3")
            lim.set("effort", lim.get("effort", "1e6"))
            lim.set("velocity", lim.get("velocity", "1e6"))
        actuated.append(name)
    if not actuated:
        raise _urdf_error(p, "has no revolute/continuous <joint>: nothing to actuate")
    return ET.tostring(root, encoding="unicode"), actuated


class _quiet_stderr:
    """Context manager: file descriptor 2 sent to /dev/null (C++ parser chatter)."""

    def __enter__(self):
        import os
        import sys

        try:
            sys.stderr.flush()
            self._saved = os.dup(2)
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 2)
            os.close(devnull)
        except OSError:  # pragma: no cover - no fd 2
            self._saved = None
        return self

    def __exit__(self, *exc):
        import os

        if self._saved is not None:
            os.dup2(self._saved, 2)
            os.close(self._saved)
        return False


_UPPER_MASKS: dict[int, np.ndarray] = {}


def _symmetric_from_upper(M) -> np.ndarray:
    """A new symmetric matrix from the upper triangle of ``M`` (pinocchio fills only that one):
    the values of ``np.triu(M) + np.triu(M, 1).T``, without its per-call index arrays."""
    M = np.asarray(M)
    n = M.shape[-1]
    mask = _UPPER_MASKS.get(n)
    if mask is None:
        mask = _UPPER_MASKS[n] = np.triu(np.ones((n, n), dtype=bool))
    return np.where(mask, M, M.T)


class URDFLinks:
    """Link dynamics of any serial URDF through pinocchio (optional extra ``[arm]``).

    Parameters
    ----------
    path : str or Path
        URDF file (kinematics and inertials are used; meshes are ignored).
    gravity : float
        Gravitational acceleration along −z [m/s²] (default 9.81).
    payload_scale : float
        Factor on the last body's mass and inertia [-], > 0 (default 1; see
        :meth:`with_payload_scale`).

    Raises
    ------
    InvalidParameterError
        A file that cannot be read or parsed, a joint type other than revolute/continuous,
        or a joint that moves no mass (the message names it).
    MissingDependencyError
        pinocchio is not installed (the message gives the install command).

    Notes
    -----
    The pinocchio ``Model`` and one ``Data`` are built once; a pickled ``URDFLinks`` carries
    only its path and options and rebuilds them (one ``Data`` per worker process). Batched
    inputs are evaluated point by point.

    Examples
    --------
    >>> import importlib.resources
    >>> import flexjoint as fj
    >>> urdf = importlib.resources.files("flexjoint") / "data" / "robots" / "planar2.urdf"
    >>> links = fj.URDFLinks(urdf)                    # the URDF of fj.Planar2Links()
    >>> links.n_joints, links.joint_names
    (2, ['joint1', 'joint2'])
    >>> links.gravity([0.0, 0.0]).round(4).tolist()   # equals the closed form [N·m]
    [11.772, 1.962]
    """

    def __init__(self, path, *, gravity: float = G0, payload_scale: float = 1.0):
        self.path = str(Path(path))
        self.gravity_value = check_real("gravity", gravity)
        self.payload_scale = check_positive("payload_scale", payload_scale)
        self._build()

    def _build(self) -> None:
        pin = require_pinocchio()
        text, names = load_urdf_text(self.path)
        from flexjoint._io import captured_native_stderr

        try:
            with captured_native_stderr() as native:   # urdfdom prints its errors to fd 2
                model = pin.buildModelFromXML(text)
        except (RuntimeError, ValueError) as exc:
            why = next((ln.removeprefix("Error:").strip() for ln in native), "")
            raise _urdf_error(self.path, f"pinocchio could not build it: {exc}"
                              + (f" (urdfdom: {why})" if why else "")) from None
        if model.nq != model.nv:
            raise _urdf_error(self.path, f"nq = {model.nq} != nv = {model.nv}; only 1-DoF joints "
                                         "are supported")
        model.gravity.linear = np.array([0.0, 0.0, -self.gravity_value])
        if self.payload_scale != 1.0:
            # the last body (with every fixed child merged into it by pinocchio): mass and
            # rotational inertia about its centre of mass scaled, centre of mass unchanged
            last = model.njoints - 1
            inert = model.inertias[last]
            model.inertias[last] = pin.Inertia(inert.mass * self.payload_scale,
                                               np.array(inert.lever),
                                               np.array(inert.inertia) * self.payload_scale)
        self._pin = pin
        self.model = model
        self.data = model.createData()
        self.n_joints = int(model.nv)
        self.joint_names = [model.names[i] for i in range(1, model.njoints)]
        self.lower_limits = np.array(model.lowerPositionLimit, dtype=float)
        self.upper_limits = np.array(model.upperPositionLimit, dtype=float)
        self._check_mass_matrix()

    def _check_mass_matrix(self) -> None:
        """Refuse a model whose ``M(q)`` is not positive definite at ``q = 0`` (clipped to the
        joint limits): a joint that moves no mass or inertia; forward dynamics would divide
        by zero."""
        q = np.clip(np.zeros(self.n_joints), self.lower_limits, self.upper_limits)
        M = self._mass(q)
        lam, vec = np.linalg.eigh(M) if np.all(np.isfinite(M)) else (np.array([np.nan]), None)
        scale = max(float(np.abs(M).max()), 1e-300) if np.all(np.isfinite(M)) else 1.0
        if not lam[0] > 1e-12 * scale:
            j = 0 if vec is None else int(np.argmax(np.abs(vec[:, 0])))
            raise _urdf_error(self.path, f"the mass matrix M(q) is not positive definite "
                                         f"(smallest eigenvalue {lam[0]:.3g} kg m^2): joint "
                                         f"{self.joint_names[j]!r} moves no mass or inertia; "
                                         "give the links after it a positive <mass> and "
                                         "<inertia>")

    def __getstate__(self):
        return {"path": self.path, "gravity_value": self.gravity_value,
                "payload_scale": self.payload_scale}

    def __setstate__(self, state):
        self.path = state["path"]
        self.gravity_value = state["gravity_value"]
        self.payload_scale = state.get("payload_scale", 1.0)
        self._build()

    def __repr__(self) -> str:
        extra = "" if self.payload_scale == 1.0 else f", payload_scale={self.payload_scale!r}"
        return f"URDFLinks({self.path!r}, gravity={self.gravity_value!r}{extra})"

    def with_payload_scale(self, scale: float) -> URDFLinks:
        """The same URDF with the last body's mass and inertia scaled by ``scale`` (> 0).

        The last body is the child of the last actuated joint with every link fixed to it
        (pinocchio merges them); its centre of mass is kept. Scales compound
        (``self.payload_scale * scale``).

        Parameters
        ----------
        scale : float
            Factor on the last body's mass and inertia [-], > 0.

        Returns
        -------
        URDFLinks
            A new model of the same file; ``self`` is unchanged.

        Examples
        --------
        >>> import importlib.resources
        >>> import flexjoint as fj
        >>> urdf = importlib.resources.files("flexjoint") / "data" / "robots" / "planar2.urdf"
        >>> links = fj.URDFLinks(urdf)  # the URDF of fj.Planar2Links()
        >>> links.with_payload_scale(1.5).with_payload_scale(2.0).payload_scale
        3.0
        """
        s = check_positive("payload scale", scale)
        return URDFLinks(self.path, gravity=self.gravity_value,
                         payload_scale=self.payload_scale * s)

    # batch helper ---------------------------------------------------------------------------
    def _map(self, fn, out_tail, *arrays):
        n = self.n_joints
        arrs = [_as_joint_array(name, a, n) for name, a in arrays]
        batch = np.broadcast_shapes(*(a.shape[:-1] for a in arrs))
        arrs = [np.broadcast_to(a, batch + (n,)).reshape(-1, n) for a in arrs]
        out = np.empty((arrs[0].shape[0],) + out_tail)
        for k in range(out.shape[0]):
            out[k] = fn(*(np.ascontiguousarray(a[k]) for a in arrs))
        return out.reshape(batch + out_tail)

    def _mass(self, q):
        M = self._pin.crba(self.model, self.data, q)
        return _symmetric_from_upper(M)

    def mass_matrix(self, q):
        """``M(q)`` [kg·m²] (CRBA), symmetric positive definite.

        Parameters
        ----------
        q : array_like
            Joint angles [rad], shape ``(..., n)``.

        Returns
        -------
        numpy.ndarray
            Shape ``(..., n, n)``.

        Examples
        --------
        >>> import importlib.resources
        >>> import flexjoint as fj
        >>> urdf = importlib.resources.files("flexjoint") / "data" / "robots" / "planar2.urdf"
        >>> links = fj.URDFLinks(urdf)  # the URDF of fj.Planar2Links()
        >>> links.mass_matrix([0.3, 0.5]).round(4).tolist()
        [[0.6455, 0.1411], [0.1411, 0.0533]]
        """
        n = self.n_joints
        return self._map(self._mass, (n, n), ("q", q))

    def bias(self, q, qd):
        """Coriolis/centrifugal torques ``c(q, q̇)`` [N·m] (no gravity).

        Parameters
        ----------
        q : array_like
            Joint angles [rad], shape ``(..., n)``.
        qd : array_like
            Joint velocities [rad/s], shape ``(..., n)``.

        Returns
        -------
        numpy.ndarray
            Shape ``(..., n)``.

        Examples
        --------
        >>> import importlib.resources
        >>> import flexjoint as fj
        >>> urdf = importlib.resources.files("flexjoint") / "data" / "robots" / "planar2.urdf"
        >>> links = fj.URDFLinks(urdf)  # the URDF of fj.Planar2Links()
        >>> links.bias([0.3, 0.5], [1.0, -0.5]).round(4).tolist()
        [0.036, 0.0479]
        """
        n = self.n_joints
        pin, model, data = self._pin, self.model, self.data

        def f(qq, vv):
            return pin.nle(model, data, qq, vv) - pin.computeGeneralizedGravity(model, data, qq)

        return self._map(f, (n,), ("q", q), ("qd", qd))

    def gravity(self, q):
        """Gravity torques ``g(q)`` [N·m].

        Parameters
        ----------
        q : array_like
            Joint angles [rad], shape ``(..., n)``.

        Returns
        -------
        numpy.ndarray
            Shape ``(..., n)``.

        Examples
        --------
        >>> import importlib.resources
        >>> import flexjoint as fj
        >>> urdf = importlib.resources.files("flexjoint") / "data" / "robots" / "planar2.urdf"
        >>> links = fj.URDFLinks(urdf)  # the URDF of fj.Planar2Links()
        >>> links.gravity([0.3, 0.5]).round(4).tolist()
        [10.7388, 1.3669]
        """
        pin, model, data = self._pin, self.model, self.data
        return self._map(lambda qq: pin.computeGeneralizedGravity(model, data, qq),
                         (self.n_joints,), ("q", q))

    def inverse_dynamics(self, q, qd, qdd):
        """``τ = M(q) q̈ + c(q, q̇) + g(q)`` [N·m] (RNEA).

        Parameters
        ----------
        q : array_like
            Joint angles [rad], shape ``(..., n)``.
        qd : array_like
            Joint velocities [rad/s], shape ``(..., n)``.
        qdd : array_like
            Joint accelerations [rad/s²], shape ``(..., n)``.

        Returns
        -------
        numpy.ndarray
            Shape ``(..., n)``.

        Examples
        --------
        >>> import importlib.resources
        >>> import flexjoint as fj
        >>> urdf = importlib.resources.files("flexjoint") / "data" / "robots" / "planar2.urdf"
        >>> links = fj.URDFLinks(urdf)  # the URDF of fj.Planar2Links()
        >>> links.inverse_dynamics([0.3, 0.5], [1.0, -0.5], [0.0, 0.0]).round(4).tolist()
        [10.7747, 1.4149]
        """
        pin, model, data = self._pin, self.model, self.data
        return self._map(lambda a, b, c: pin.rnea(model, data, a, b, c), (self.n_joints,),
                         ("q", q), ("qd", qd), ("qdd", qdd))

    def acceleration(self, q, qd, tau):
        """Forward dynamics ``q̈ = M⁻¹(τ − c − g)`` [rad/s²] (ABA).

        Parameters
        ----------
        q : array_like
            Joint angles [rad], shape ``(..., n)``.
        qd : array_like
            Joint velocities [rad/s], shape ``(..., n)``.
        tau : array_like
            Joint torques [N·m], shape ``(..., n)``.

        Returns
        -------
        numpy.ndarray
            Shape ``(..., n)``.

        Examples
        --------
        >>> import importlib.resources
        >>> import flexjoint as fj
        >>> urdf = importlib.resources.files("flexjoint") / "data" / "robots" / "planar2.urdf"
        >>> links = fj.URDFLinks(urdf)  # the URDF of fj.Planar2Links()
        >>> q, qd = [0.3, 0.5], [1.0, -0.5]
        >>> links.acceleration(q, qd, links.gravity(q)).round(4).tolist()  # q̈ = −M⁻¹ c
        [0.3338, -1.7819]
        """
        pin, model, data = self._pin, self.model, self.data
        return self._map(lambda a, b, c: pin.aba(model, data, a, b, c), (self.n_joints,),
                         ("q", q), ("qd", qd), ("tau", tau))

    def gravity_jacobian(self, q):
        """``∂g/∂q`` [N·m/rad] (symmetrised: the Hessian of the potential).

        Parameters
        ----------
        q : array_like
            Joint angles [rad], shape ``(..., n)``.

        Returns
        -------
        numpy.ndarray
            Shape ``(..., n, n)``.

        Examples
        --------
        >>> import importlib.resources
        >>> import flexjoint as fj
        >>> urdf = importlib.resources.files("flexjoint") / "data" / "robots" / "planar2.urdf"
        >>> links = fj.URDFLinks(urdf)  # the URDF of fj.Planar2Links()
        >>> links.gravity_jacobian([0.3, 0.5]).round(4).tolist()
        [[-4.3065, -1.4075], [-1.4075, -1.4075]]
        """
        n = self.n_joints
        pin, model, data = self._pin, self.model, self.data

        def f(qq):
            G = np.array(pin.computeGeneralizedGravityDerivatives(model, data, qq))
            return 0.5 * (G + G.T)

        return self._map(f, (n, n), ("q", q))

    def _tau_dot(self, q, v, a, qd, vd, ad):
        """``J_q q̇ + J_v q̈ + M q⃛`` with pinocchio's RNEA derivatives at ``(q, v, a)``."""
        dq, dv, M = self._pin.computeRNEADerivatives(self.model, self.data, q, v, a)
        M = _symmetric_from_upper(M)
        return np.asarray(dq) @ qd + np.asarray(dv) @ vd + M @ ad

    def gravity_derivatives(self, qs):
        """``g``, ``ġ = G q̇`` (exact), ``g̈ = G q̈ + d/ds[G(q + s q̇)] q̇`` (4th-order difference).

        Parameters
        ----------
        qs : array_like
            ``q, q̇, q̈`` [rad, rad/s, rad/s²], shape ``(3, ..., n)``.

        Returns
        -------
        numpy.ndarray
            ``g, ġ, g̈`` [N·m, N·m/s, N·m/s²], shape ``(3, ..., n)``.

        Examples
        --------
        >>> import importlib.resources
        >>> import flexjoint as fj
        >>> urdf = importlib.resources.files("flexjoint") / "data" / "robots" / "planar2.urdf"
        >>> links = fj.URDFLinks(urdf)  # the URDF of fj.Planar2Links()
        >>> qs = [[0.3, 0.5], [1.0, -0.5], [0.0, 0.0]]
        >>> links.gravity_derivatives(qs).round(4).tolist()
        [[10.7388, 1.3669], [-3.6028, -0.7037], [-9.7136, -0.3417]]
        """
        qs = np.asarray(qs, dtype=float)
        n = self.n_joints
        batch = qs.shape[1:-1]
        flat = qs.reshape(qs.shape[0], -1, n)
        out = np.empty((3, flat.shape[1], n))
        pin, model, data = self._pin, self.model, self.data
        h = self.fd_step

        def G(qq):
            return np.asarray(pin.computeGeneralizedGravityDerivatives(model, data, qq))

        for k in range(flat.shape[1]):
            q, v, a = (np.ascontiguousarray(flat[i, k]) for i in range(3))
            out[0, k] = pin.computeGeneralizedGravity(model, data, q)
            G0_ = G(q)
            out[1, k] = G0_ @ v
            d1 = (G(q + h * v) - G(q - h * v)) @ v / (2.0 * h)
            d2 = (G(q + 2.0 * h * v) - G(q - 2.0 * h * v)) @ v / (4.0 * h)
            out[2, k] = G0_ @ a + (4.0 * d1 - d2) / 3.0
        return out.reshape((3,) + batch + (n,))

    #: step of the directional finite difference in :meth:`inverse_dynamics_derivatives` [s]
    fd_step = 1e-3

    def inverse_dynamics_derivatives(self, qs):
        """``τ`` by RNEA, ``τ̇`` exactly from pinocchio's first-order RNEA derivatives, ``τ̈``.

        ``τ̈ = d/ds[J_q(p(s)) q̇ + J_v(p(s)) q̈ + M(p(s)) q⃛] + J_q q̈ + J_v q⃛ + M q⁗`` where
        ``p(s) = (q + s q̇, q̇ + s q̈, q̈ + s q⃛)`` and the directional derivative is a
        4th-order central difference (Richardson, steps ``h`` and ``2h``, ``h = fd_step``):
        truncation ~h⁴, rounding ~1e-16/h relative; the relative error of ``τ̈`` is ~1e-10
        (measured against the planar2 closed form on its URDF in the tests).

        Parameters
        ----------
        qs : array_like
            ``q, q̇, q̈, q⃛, q⁗`` [rad, rad/s, ..., rad/s⁴], shape ``(5, ..., n)``.

        Returns
        -------
        numpy.ndarray
            ``τ, τ̇, τ̈`` [N·m, N·m/s, N·m/s²], shape ``(3, ..., n)``.

        Examples
        --------
        >>> import importlib.resources
        >>> import flexjoint as fj
        >>> urdf = importlib.resources.files("flexjoint") / "data" / "robots" / "planar2.urdf"
        >>> links = fj.URDFLinks(urdf)  # the URDF of fj.Planar2Links()
        >>> qs = [[0.3, 0.5], [1.0, -0.5], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]
        >>> links.inverse_dynamics_derivatives(qs).round(4).tolist()
        [[10.7747, 1.4149], [-3.6357, -0.7476], [-9.7226, -0.3537]]
        """
        qs = _check_qs(qs, self.n_joints)
        n = self.n_joints
        batch = qs.shape[1:-1]
        flat = qs.reshape(qs.shape[0], -1, n)
        out = np.empty((3, flat.shape[1], n))
        pin, model, data = self._pin, self.model, self.data
        h = self.fd_step
        for k in range(flat.shape[1]):
            q, v, a, j, s = (np.ascontiguousarray(flat[i, k]) for i in range(5))
            out[0, k] = pin.rnea(model, data, q, v, a)
            out[1, k] = self._tau_dot(q, v, a, v, a, j)

            def F(e, q=q, v=v, a=a, j=j):
                return self._tau_dot(q + e * v, v + e * a, a + e * j, v, a, j)

            d1 = (F(h) - F(-h)) / (2.0 * h)
            d2 = (F(2.0 * h) - F(-2.0 * h)) / (4.0 * h)
            dF = (4.0 * d1 - d2) / 3.0
            out[2, k] = dF + self._tau_dot(q, v, a, a, j, s)
        return out.reshape((3,) + batch + (n,))
