"""The Controller seam: maps (t, plant state, reference, controller state) to the input ``u``.

Error coordinates of eqs. 3-5 (shared by every controller):

* ``e1 = r - ϑ`` (motor tracking error, eq. 3), ``e2 = ė1 = ṙ - ϑ̇``;
* ``u = -τ_m / J_m`` (so ``τ_m = -J_m u``);
* ``φ = (K/J_m)(ϑ - η) + r̈`` (eq. 5, with ``r - e1 = ϑ``);
* ``ė2 = u + φ - d/J_m`` (the motor-side disturbance ``d`` is unknown to the controller).

Here ``r`` is the motor reference ϑ̃ with derivatives ``ref = (r, ṙ, r̈)``.

Subclasses are frozen dataclasses whose fields are the gains (validated in
``__post_init__``) and implement :meth:`Controller._evaluate_impl`; the public
:meth:`Controller.evaluate` validates shapes and does the bookkeeping (template method).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import asdict, dataclass, fields
from typing import Any, ClassVar

import numpy as np

from flexjoint.errors import InvalidParameterError, check_array, reject_unknown
from flexjoint.models.params import JointParams

__all__ = ["Controller", "ControlOutput", "tracking_errors", "phi", "stack_controllers"]


@dataclass(frozen=True)
class ControlOutput:
    """Result of one controller evaluation (arrays over the batch shape).

    Attributes
    ----------
    u : ndarray, shape batch
        Control input ``u = -τ_m/J_m`` [rad/s²].
    s : ndarray, shape batch
        Sliding variable [rad/s].
    z_dot : ndarray, shape (*batch, n_states)
        Time derivative of the controller's internal states (empty trailing axis if none).
    """

    u: np.ndarray
    s: np.ndarray
    z_dot: np.ndarray


def tracking_errors(x, ref):
    """``(e1, e2) = (r - ϑ, ṙ - ϑ̇)`` (eq. 3 and its derivative); ``x`` (...,4), ``ref`` (3,...)."""
    return ref[0] - x[..., 2], ref[1] - x[..., 3]


def phi(x, ref, params: JointParams):
    """``φ = (K/J_m)(ϑ - η) + r̈`` of eq. 5 [rad/s²] (``ϑ = r - e1``, ``η = x1``)."""
    return params.K / params.J_m * (x[..., 2] - x[..., 0]) + ref[2]


class Controller(ABC):
    """Base class of tracking controllers for the error system (5).

    Attributes
    ----------
    n_states : int
        Number of internal controller states integrated by the simulator
        (0 for the fixed-time NTSMC, 1 for the integral surface of the finite-time NTSMC).
    name : str
        Short identifier used in metadata and on the command line.
    """

    n_states: ClassVar[int] = 0
    name: ClassVar[str] = "controller"

    # -- public API -------------------------------------------------------------------------
    def evaluate(self, t, x, ref, z=None, params: JointParams | None = None) -> ControlOutput:
        """Control input, sliding variable and internal-state derivative.

        Parameters
        ----------
        t : float or ndarray
            Time [s] (the laws here are time invariant given ``ref``).
        x : array_like, shape ``(*batch, 4)``
            Plant state (η, η̇, ϑ, ϑ̇) [rad, rad/s].
        ref : array_like, shape ``(3, *batch)`` (broadcastable)
            Motor reference and its first two derivatives (ϑ̃, ϑ̃', ϑ̃'') [rad, rad/s, rad/s²].
        z : array_like, shape ``(*batch, n_states)``, optional
            Internal controller states; zeros if omitted.
        params : JointParams
            Plant parameters the controller uses in φ (the nominal model).

        Returns
        -------
        ControlOutput
        """
        if not isinstance(params, JointParams):
            raise InvalidParameterError(
                f"params must be a JointParams, got {type(params).__name__}; "
                "pass e.g. JointParams.paper()"
            )
        x = check_array("x", x, shape_last=4)
        ref = check_array("ref", ref)
        if ref.ndim == 0 or ref.shape[0] != 3:
            raise InvalidParameterError(
                f"ref must have shape (3, ...) = (ϑ̃, ϑ̃', ϑ̃''), got shape {ref.shape}"
            )
        batch = x.shape[:-1]
        try:
            np.broadcast_shapes(ref.shape[1:], batch)
        except ValueError:
            raise InvalidParameterError(
                f"ref shape {ref.shape} does not broadcast with x shape {x.shape}"
            ) from None
        if z is None:
            z = np.zeros((*batch, self.n_states))
        else:
            z = check_array("z", z)
            if z.shape != (*batch, self.n_states):
                raise InvalidParameterError(
                    f"z must have shape {(*batch, self.n_states)} for {type(self).__name__}, "
                    f"got {z.shape}"
                )
        u, s, z_dot = self._evaluate_impl(t, x, ref, z, params)
        shape = np.broadcast_shapes(batch, ref.shape[1:])
        return ControlOutput(
            u=np.broadcast_to(u, shape).copy(),
            s=np.broadcast_to(s, shape).copy(),
            z_dot=np.broadcast_to(z_dot, (*shape, self.n_states)).copy(),
        )

    def initial_state(self, x0, ref0) -> np.ndarray:
        """Initial internal states ``z(0)`` (shape ``(*batch, n_states)``); zeros by default."""
        x0 = np.asarray(x0, dtype=float)
        return np.zeros((*x0.shape[:-1], self.n_states))

    def gains(self) -> dict[str, Any]:
        """The controller's parameters as a plain dict (field name -> value)."""
        return asdict(self)  # type: ignore[call-overload]

    def to_dict(self) -> dict[str, Any]:
        """Gains plus the controller type (JSON-friendly)."""
        return {"type": self.name, **self.gains()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Controller:
        """Build from a dict of gains (unknown keys rejected by name)."""
        data = {k: v for k, v in data.items() if k != "type"}
        reject_unknown(data, [f.name for f in fields(cls)],  # type: ignore[arg-type]
                       context=f"{cls.__name__} gains")
        return cls(**data)

    # -- implementation hook ----------------------------------------------------------------
    @abstractmethod
    def _evaluate_impl(self, t, x, ref, z, params: JointParams):
        """Return ``(u, s, z_dot)`` for validated arrays (no validation here: hot path)."""


def stack_controllers(controllers) -> Controller:
    """One controller object evaluating a batch of same-type controllers at once.

    Every numeric attribute (gains and derived constants) becomes an array of shape ``(B,)``
    that broadcasts against the batch axis of ``x``/``ref``; string attributes (e.g. the
    ``fe1`` form) must agree. Used by :func:`flexjoint.simulation.driver` for a sequence of
    controllers; the result bypasses validation (each member was validated) and is private.
    """
    controllers = tuple(controllers)
    if not controllers:
        raise InvalidParameterError("controller sequence must not be empty")
    first = controllers[0]
    cls = type(first)
    for c in controllers:
        if type(c) is not cls:
            raise InvalidParameterError(
                "a controller sequence must hold one controller type, got "
                f"{cls.__name__} and {type(c).__name__}; simulate them separately"
            )
    if len(controllers) == 1:
        return first
    obj = object.__new__(cls)
    for key, val in vars(first).items():
        vals = [vars(c)[key] for c in controllers]
        if isinstance(val, str):
            if any(v != val for v in vals):
                raise InvalidParameterError(
                    f"controllers in one batch must share {key!r}, got {sorted(set(vals))}"
                )
            object.__setattr__(obj, key, val)
        else:
            object.__setattr__(obj, key, np.array(vals, dtype=float))
    return obj
