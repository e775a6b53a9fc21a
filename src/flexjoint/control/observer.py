"""Link-state observers for motor-side sensing (issue 27, item 2), single joint.

The laws need the link angle q (through φ = (K/J_m)(θ − q) + r̈) and the motor rate θ̇; a
drive with only a motor encoder measures θ. A sampled model-based observer estimates the
state ``x = (q, q̇, θ, θ̇)`` from ``y_k = θ̃_k`` (the quantised motor angle) and the torque
``τ_k`` actually applied (after delay, rate limit and saturation, which the drive knows).

Model (the controller's, no friction): ``J_l q̈ + Mgl sin q = K(θ − q)``,
``J_m θ̈ + K(θ − q) = τ``. Its linearisation about ``q = 0``::

    ẋ = A x + B τ,   A = [[0, 1, 0, 0], [−(K+Mgl)/J_l, 0, K/J_l, 0],
                          [0, 0, 0, 1], [K/J_m, 0, −K/J_m, 0]],   B = (0, 0, 0, 1/J_m),
    y = C x,  C = (0, 0, 1, 0);   Φ = e^{AT},  Γ = ∫_0^T e^{As} ds B  (exact ZOH).

Both observers are current estimators (the correction uses the sample's own measurement)::

    predict   x̄_k = F(x̂_{k−1}, τ_{k−1})
    correct   x̂_k = x̄_k + M (y_k − C x̄_k)

:class:`LuenbergerObserver`: ``F = Φ x̂ + Γ τ`` (the linear model). :class:`NonlinearObserver`:
``F`` = RK4 of the nonlinear model (its gravity term ``Mgl sin q̂``) over the sample with the
held torque (the substeps of the plant). On the linear model the estimation error obeys
``e_k = (I − M C) Φ e_{k−1}``; ``M`` places the eigenvalues of ``(I − MC)Φ = Φ − M(CΦ)`` at
``z_i = exp(p_i T)`` (scipy's ``place_poles`` on the dual pair ``(Φᵀ, (CΦ)ᵀ)``), the discrete
images of the continuous poles ``p_i``: the error decays like ``exp(max Re p_i · t)``.

Poles: four distinct values with negative real parts (complex ones in conjugate pairs), or,
by default, ``p = −scale·ω·(1, 1.15, 1.3, 1.45)`` with ``ω = √(K(1/J_l + 1/J_m))`` the model's
two-mass mode (``scale = 10``: ``p ≈ −52 … −75 rad/s`` for the paper's plant).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from flexjoint.errors import InvalidParameterError, suggest_keywords

__all__ = ["ObserverSpec", "LuenbergerObserver", "NonlinearObserver", "ObserverDesign",
           "ArmObserverDesign",
           "ObserverPoleError", "linear_model", "arm_linear_model", "DEFAULT_POLE_SHAPE"]

#: the default poles relative to ``−scale·ω``
DEFAULT_POLE_SHAPE = (1.0, 1.15, 1.3, 1.45)


class ObserverPoleError(InvalidParameterError):
    """Observer poles that are not a stable, distinct, conjugate-closed set (a ValueError)."""


def linear_model(model) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C)`` of the single joint linearised about ``q = 0`` (module docstring)."""
    K, Jm, Jl, Mgl = (float(model.K), float(model.J_m), float(model.J_l), float(model.Mgl))
    A = np.array([[0.0, 1.0, 0.0, 0.0],
                  [-(K + Mgl) / Jl, 0.0, K / Jl, 0.0],
                  [0.0, 0.0, 0.0, 1.0],
                  [K / Jm, 0.0, -K / Jm, 0.0]])
    B = np.array([0.0, 0.0, 0.0, 1.0 / Jm])
    C = np.array([0.0, 0.0, 1.0, 0.0])
    return A, B, C


def arm_linear_model(arm, q0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C)`` of an elastic-joint arm linearised at rest at ``q0`` (deviations from
    ``x* = (q0, 0, q0 + K⁻¹g(q0), 0)``, ``τ* = g(q0)``): ``M(q0) δq̈ = K(δθ − δq) +
    D(δθ̇ − δq̇) − D_l δq̇ − G'(q0) δq``, ``B δθ̈ = δτ − K(δθ − δq) − D(δθ̇ − δq̇) − F_m δθ̇``
    (the velocity products vanish at rest), ``y = θ``."""
    n = arm.n_joints
    q0 = np.asarray(q0, dtype=float)
    Mi = np.linalg.inv(np.asarray(arm.links.mass_matrix(q0), dtype=float))
    Gq = np.asarray(arm.links.gravity_jacobian(q0), dtype=float)
    K = np.diag(np.asarray(arm.K, dtype=float))
    D = np.diag(np.broadcast_to(np.asarray(arm.D, dtype=float), (n,)))
    Dl = np.diag(np.broadcast_to(np.asarray(arm.D_l, dtype=float), (n,)))
    Fm = np.diag(np.broadcast_to(np.asarray(arm.F_m, dtype=float), (n,)))
    Bi = np.diag(1.0 / np.asarray(arm.B, dtype=float))
    Z, eye = np.zeros((n, n)), np.eye(n)
    A = np.block([[Z, eye, Z, Z], [-Mi @ (K + Gq), -Mi @ (D + Dl), Mi @ K, Mi @ D],
                  [Z, Z, Z, eye], [Bi @ K, Bi @ D, -Bi @ K, -Bi @ (D + Fm)]])
    B = np.vstack([Z, Z, Z, Bi])
    C = np.hstack([Z, Z, eye, Z])
    return A, B, C


def _check_poles(poles) -> tuple[complex, ...]:
    try:
        p = tuple(complex(v) for v in poles)
    except (TypeError, ValueError):
        raise ObserverPoleError(
            f"observer poles must be 4 numbers [rad/s] with negative real parts, got "
            f"{poles!r}") from None
    if len(p) != 4:
        raise ObserverPoleError(
            f"observer poles: the single joint's observer has 4 poles (q, q̇, θ, θ̇), got "
            f"{len(p)}: {poles!r}")
    for v in p:
        if not (math.isfinite(v.real) and math.isfinite(v.imag)):
            raise ObserverPoleError(f"observer pole {v!r} is not finite")
        if v.real >= 0.0:
            raise ObserverPoleError(
                f"observer pole {v:g} rad/s lies in the closed right half-plane (real part "
                f"{v.real:g} >= 0): the estimate would not converge; choose poles with "
                "negative real parts, e.g. -50, -60, -70, -80")
    if len(set(p)) != 4:
        raise ObserverPoleError(
            f"observer poles must be distinct (one measured output places each pole once), "
            f"got {poles!r}")
    for v in p:
        if v.imag != 0.0 and v.conjugate() not in p:
            raise ObserverPoleError(
                f"observer pole {v:g} needs its conjugate {v.conjugate():g} in the set")
    return p


@dataclass(frozen=True)
class ObserverDesign:
    """The sampled observer of one model and sample time (what the backend runs)."""

    kind: str
    sample_time: float
    poles: tuple[complex, ...]        # continuous [rad/s]
    z_poles: np.ndarray               # exp(p T)
    Phi: np.ndarray                   # (4, 4)
    Gamma: np.ndarray                 # (4,)
    M: np.ndarray                     # (4,) correction gain
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray

    @property
    def error_matrix(self) -> np.ndarray:
        """``(I − M C) Φ``: the linear estimation error's map over one sample."""
        return (np.eye(4) - np.outer(self.M, self.C)) @ self.Phi

    @property
    def decay_rate(self) -> float:
        """The promised decay rate of the error [1/s]: ``−max Re p``."""
        return -max(v.real for v in self.poles)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "sample_time_s": self.sample_time,
                "poles_rad_s": [[v.real, v.imag] for v in self.poles],
                "gain_M": self.M.tolist(), "decay_rate_1_s": self.decay_rate}

    def describe(self) -> str:
        ps = ", ".join(f"{v.real:.4g}" + (f"{v.imag:+.4g}j" if v.imag else "")
                       for v in self.poles)
        return (f"{self.kind} observer, poles {ps} rad/s, T {self.sample_time:g} s, "
                f"M = [{', '.join(f'{m:.6g}' for m in self.M)}]")


@dataclass(frozen=True)
class ArmObserverDesign:
    """The arm observer's gain ``M`` (4n, n) for one model, rest angle and sample time."""

    kind: str
    sample_time: float
    poles: tuple[complex, ...]
    M: np.ndarray
    Phi: np.ndarray
    C: np.ndarray
    q0: np.ndarray
    Gamma: np.ndarray | None = None       # (4n, n)
    x_star: np.ndarray | None = None      # (4n,) the rest state linearised about
    tau_star: np.ndarray | None = None    # (n,) its torque g(q0)

    @property
    def decay_rate(self) -> float:
        return -max(v.real for v in self.poles)

    @property
    def error_matrix(self) -> np.ndarray:
        """``(I − M C) Φ``: the linear estimation error's map over one sample."""
        return (np.eye(self.Phi.shape[0]) - self.M @ self.C) @ self.Phi

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "sample_time_s": self.sample_time,
                "poles_rad_s": [[v.real, v.imag] for v in self.poles],
                "gain_M": self.M.tolist(), "linearised_at_q_rad": self.q0.tolist(),
                "decay_rate_1_s": self.decay_rate}

    def describe(self) -> str:
        return (f"arm {self.kind} observer, poles {self.poles[0].real:.4g} … "
                f"{self.poles[-1].real:.4g} rad/s ({len(self.poles)}), linearised at rest at "
                f"q = ({', '.join(f'{v:.4g}' for v in self.q0)}) rad, T {self.sample_time:g} s")


class ObserverSpec:
    """Base of the observer choices: poles (or the default scale), designed per model and
    sample time by :meth:`design`."""

    kind = "observer"
    poles: Any
    scale: float

    def _post(self) -> None:
        s = self.scale
        if isinstance(s, bool) or not isinstance(s, (int, float, np.integer, np.floating)) \
                or not (math.isfinite(float(s)) and float(s) > 0.0):
            raise ObserverPoleError(
                f"{type(self).__name__}.scale must be a finite number > 0 (poles at "
                f"-scale·ω·{DEFAULT_POLE_SHAPE}), got {s!r}")
        object.__setattr__(self, "scale", float(s))
        if self.poles is not None:
            object.__setattr__(self, "poles", _check_poles(self.poles))

    def poles_for(self, model) -> tuple[complex, ...]:
        """The continuous poles for ``model`` [rad/s]."""
        if self.poles is not None:
            return tuple(self.poles)
        w = math.sqrt(model.K * (1.0 / model.J_l + 1.0 / model.J_m))
        return tuple(complex(-self.scale * w * f) for f in DEFAULT_POLE_SHAPE)

    def design(self, model, sample_time: float) -> ObserverDesign:
        """Φ, Γ and the gain M for ``model`` (a JointParams) sampled every ``sample_time``."""
        from scipy.linalg import expm
        from scipy.signal import place_poles

        T = float(sample_time)
        if not (math.isfinite(T) and T > 0.0):
            raise InvalidParameterError(
                f"the observer runs in a sampled controller: sample_time must be > 0 s, got "
                f"{sample_time!r}")
        A, B, C = linear_model(model)
        aug = np.zeros((5, 5))
        aug[:4, :4] = A * T
        aug[:4, 4] = B * T
        E = expm(aug)
        Phi, Gamma = E[:4, :4], E[:4, 4]
        poles = self.poles_for(model)
        z = np.exp(np.array(poles) * T)
        if len(set(np.round(z, 15))) != 4:
            raise ObserverPoleError(
                f"observer poles {poles} map to coinciding discrete poles at T = {T:g} s")
        CP = (C @ Phi)[:, None]
        try:
            res = place_poles(Phi.T, CP, z)
        except (ValueError, np.linalg.LinAlgError) as exc:
            raise ObserverPoleError(f"observer poles {poles}: {exc}") from None
        M = np.real(res.gain_matrix.T[:, 0])
        return ObserverDesign(kind=self.kind, sample_time=T, poles=poles, z_poles=z, Phi=Phi,
                              Gamma=Gamma, M=M, A=A, B=B, C=C)

    def design_arm(self, arm, q0, sample_time: float) -> ArmObserverDesign:
        """The arm observer's gain for ``arm`` linearised at rest at ``q0`` [rad] (module
        docstring, "Arms"): ``y = θ`` (n motor angles), ``(I − MC)Φ`` placed at
        ``exp(p T)`` (scipy ``place_poles``, multi-output); default poles
        ``−scale·ω·linspace(1, 1.6, 4n)`` with ``ω`` the linear model's fastest mode. For the
        :class:`LuenbergerObserver` also ``Γ``, the rest state ``x*`` and its torque
        ``τ* = g(q0)`` of the prediction ``x̄ = x* + Φ(x̂ − x*) + Γ(τ − τ*)``."""
        from scipy.linalg import expm
        from scipy.signal import place_poles

        T = float(sample_time)
        if not (math.isfinite(T) and T > 0.0):
            raise InvalidParameterError(f"sample_time must be > 0 s, got {sample_time!r}")
        if self.poles is not None:
            raise ObserverPoleError(
                "explicit poles are single-joint (4 values); give the arm observer a scale")
        n = arm.n_joints
        q0 = np.asarray(q0, dtype=float)
        A, Bm, C = arm_linear_model(arm, q0)
        aug = np.zeros((5 * n, 5 * n))
        aug[:4 * n, :4 * n] = A * T
        aug[:4 * n, 4 * n:] = Bm * T
        E = expm(aug)
        Phi, Gamma = E[:4 * n, :4 * n], E[:4 * n, 4 * n:]
        w = float(np.sqrt(np.max(np.abs(np.linalg.eigvals(A @ A)))))
        poles = tuple(complex(-self.scale * w * f) for f in np.linspace(1.0, 1.6, 4 * n))
        z = np.exp(np.array(poles) * T)
        try:
            with warnings.catch_warnings():     # place_poles' iteration note; checked below
                warnings.simplefilter("ignore", UserWarning)
                res = place_poles(Phi.T, (C @ Phi).T, z)
        except (ValueError, np.linalg.LinAlgError) as exc:
            raise ObserverPoleError(f"arm observer poles {poles}: {exc}") from None
        Mg = np.real(res.gain_matrix.T)
        got = np.sort_complex(np.linalg.eigvals((np.eye(4 * n) - Mg @ C) @ Phi))
        if not np.allclose(got, np.sort_complex(z), rtol=0.0, atol=1e-6):
            raise ObserverPoleError(
                f"arm observer: the gain does not place the poles {poles} at T = {T:g} s "
                "(placed eigenvalues differ by more than 1e-6); choose another scale")
        g0 = np.asarray(arm.links.gravity(q0), dtype=float)
        K = np.asarray(arm.K, dtype=float)
        x_star = np.concatenate([q0, np.zeros(n), q0 + g0 / K, np.zeros(n)])
        return ArmObserverDesign(kind=self.kind, sample_time=T, poles=poles,
                                 M=Mg, Phi=Phi, C=C, q0=q0, Gamma=Gamma, x_star=x_star, tau_star=g0)

    def describe(self) -> str:
        if self.poles is not None:
            return f"{self.kind} observer, poles {[complex(p) for p in self.poles]} rad/s"
        return f"{self.kind} observer, poles -{self.scale:g}·ω·{DEFAULT_POLE_SHAPE}"

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "scale": self.scale,
                "poles_rad_s": None if self.poles is None else
                [[complex(p).real, complex(p).imag] for p in self.poles]}


@suggest_keywords
@dataclass(frozen=True)
class LuenbergerObserver(ObserverSpec):
    """Linear current estimator on the model linearised about q = 0 (module docstring)."""

    poles: Any = None
    scale: float = 10.0
    kind = "luenberger"

    def __post_init__(self) -> None:
        self._post()


@suggest_keywords
@dataclass(frozen=True)
class NonlinearObserver(ObserverSpec):
    """Current estimator predicting with the nonlinear model (its gravity term ``Mgl sin q``)
    by RK4 over the sample; the gain M of the linearisation (module docstring)."""

    poles: Any = None
    scale: float = 10.0
    kind = "nonlinear"

    def __post_init__(self) -> None:
        self._post()
