"""The Controller seam: maps the error system ``(e1, e2, φ)`` of every joint to the input ``u``.

Error coordinates of eqs. 3-5 (:mod:`flexjoint.control.error_system`, shared by every
controller and every joint): ``e1 = r − θ``, ``e2 = ṙ − θ̇``, ``φ = r̈ + B⁻¹K(θ − q) (+ ...)``,
``ė2 = u + φ − B⁻¹d``, ``τ = −B u`` (single joint: ``B = J_m``).

Subclasses are frozen dataclasses whose fields are the gains (validated in
``__post_init__``) and implement the private :meth:`Controller._law`; the public
:meth:`Controller.evaluate` validates and does the bookkeeping, :meth:`Controller.law` is the
unvalidated hot path the simulation backends call (template method, as scipy's
``OdeSolver.step`` / ``_step_impl``). Laws act elementwise on arrays ``(..., n)``: one law per
joint, the same gains on every joint.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import asdict, dataclass, field, fields
from typing import Any, ClassVar

import numpy as np

from flexjoint.control.error_system import error_system
from flexjoint.errors import InvalidParameterError, check_array, reject_unknown

__all__ = ["Controller", "ControlOutput", "tracking_errors", "phi", "stack_controllers",
           "DEFAULT_SAMPLE_TIME", "check_sample_time"]

#: default sample time of every controller [s]: a 2 kHz digital controller (issue 22)
DEFAULT_SAMPLE_TIME = 5e-4


def check_sample_time(value) -> float:
    """``sample_time`` [s] as a float: finite and >= 0 (0 = the continuous idealisation)."""
    import math

    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InvalidParameterError(
            f"sample_time must be a number of seconds >= 0 (0 = continuous), got {value!r}")
    v = float(value)
    if not (math.isfinite(v) and v >= 0.0):
        raise InvalidParameterError(
            f"sample_time must be finite and >= 0 s (0 = continuous; default "
            f"{DEFAULT_SAMPLE_TIME:g} s = 2 kHz), got {value!r}")
    return v


@dataclass(frozen=True)
class ControlOutput:
    """Result of one controller evaluation.

    Attributes
    ----------
    u : ndarray
        Control input ``u = −B⁻¹ τ`` [rad/s²] (shape of ``e1``).
    z_dot : ndarray (..., n_states)
        Time derivative of the controller's internal states (trailing axis: states of one
        joint; empty if none).
    signals : dict of str -> ndarray
        Controller-specific signals (``"s"``: the sliding variable [rad/s]).
    """

    u: np.ndarray
    z_dot: np.ndarray
    signals: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def s(self) -> np.ndarray:
        """The sliding variable ``signals["s"]`` [rad/s]."""
        return self.signals["s"]


def tracking_errors(x, ref):
    """Single joint: the motor tracking errors ``(e1, e2) = (r − ϑ, ṙ − ϑ̇)`` of eq. 3.

    Parameters
    ----------
    x : ndarray, shape (..., 4)
        Plant state (η, η̇, ϑ, ϑ̇) [rad, rad/s].
    ref : ndarray, shape (3, ...)
        Motor reference (r, ṙ, r̈) [rad, rad/s, rad/s²].

    Returns
    -------
    e1, e2 : ndarray
        Position error [rad] and rate error [rad/s], shape ``x.shape[:-1]``.

    Examples
    --------
    >>> import numpy as np
    >>> from flexjoint.control.base import tracking_errors
    >>> e1, e2 = tracking_errors(np.array([0.1, 0.0, 0.12, 0.0]), np.array([0.15, 0.2, 0.5]))
    >>> round(float(e1), 12), round(float(e2), 12)
    (0.03, 0.2)
    """
    return ref[0] - x[..., 2], ref[1] - x[..., 3]


def phi(x, ref, params):
    """Single joint: the known part ``φ = (K/J_m)(ϑ − η) + r̈`` of the error system, eq. 5.

    Parameters
    ----------
    x : ndarray, shape (..., 4)
        Plant state (η, η̇, ϑ, ϑ̇) [rad, rad/s].
    ref : ndarray, shape (3, ...)
        Motor reference (r, ṙ, r̈) [rad, rad/s, rad/s²].
    params : JointParams
        The controller's model (K [N·m/rad], J_m [kg·m²]).

    Returns
    -------
    ndarray
        φ [rad/s²], shape ``x.shape[:-1]``.

    Examples
    --------
    >>> import numpy as np
    >>> import flexjoint as fj
    >>> from flexjoint.control.base import phi
    >>> x, ref = np.array([0.1, 0.0, 0.12, 0.0]), np.array([0.15, 0.2, 0.5])
    >>> round(float(phi(x, ref, fj.JointParams.paper())), 12)   # 12·0.02 + 0.5
    0.74
    """
    return params.K / params.J_m * (x[..., 2] - x[..., 0]) + ref[2]


class Controller(ABC):
    """Base class of tracking controllers for the error system (5), one law per joint.

    Attributes
    ----------
    n_states : int
        Internal controller states per joint integrated by the simulator (0 for the
        fixed-time NTSMC, 1 for the integral surface of the finite-time NTSMC).
    name : str
        Short identifier used in metadata and on the command line.
    sample_time : float
        (a field of every concrete controller) Sample time T_s [s] of the digital
        controller: the law is evaluated at t_k = t0 + k·T_s from the state at t_k and the
        torque held until t_{k+1} (zero-order hold); default
        :data:`DEFAULT_SAMPLE_TIME` (2 kHz); ``0`` is the continuous-time idealisation.

    Notes
    -----
    A subclass is a frozen dataclass of its gains (validated in ``__post_init__``) that
    implements ``_law(t, e1, e2, phi, z) -> (u, z_dot, signals)``; :meth:`evaluate` is the
    validated public entry, :meth:`law` the unvalidated one the simulation backends call.

    Examples
    --------
    >>> import flexjoint as fj
    >>> isinstance(fj.FixedTimeNTSMC(xi=0.35), fj.Controller)
    True
    >>> fj.FixedTimeNTSMC(xi=0.35).with_sample_time(0.0).sampled   # the continuous idealisation
    False
    """

    n_states: ClassVar[int] = 0
    name: ClassVar[str] = "controller"
    #: whether ``solver="auto"`` should prefer an adaptive integrator (Lipschitz laws)
    prefers_adaptive: ClassVar[bool] = False
    #: names of the arrays in :attr:`ControlOutput.signals`
    signal_names: ClassVar[tuple[str, ...]] = ("s",)

    #: overridden by the ``sample_time`` field of every concrete controller
    sample_time: float = DEFAULT_SAMPLE_TIME

    @property
    def sampled(self) -> bool:
        """True for a digital (sampled, zero-order hold) controller: ``sample_time > 0``."""
        return float(self.sample_time) > 0.0

    def with_sample_time(self, sample_time: float) -> Controller:
        """The same law with another sample time [s] (``0``: continuous); the gains'
        doubtful-setting warnings were given when this controller was built.

        Parameters
        ----------
        sample_time : float
            Sample time T_s of the zero-order hold [s], >= 0 (0: the continuous law).

        Returns
        -------
        Controller
            A copy with the same gains.

        Raises
        ------
        InvalidParameterError
            A negative or non-finite ``sample_time``.

        Examples
        --------
        >>> import flexjoint as fj
        >>> fj.FixedTimeNTSMC(xi=0.35).with_sample_time(1e-3).sample_time   # 1 kHz
        0.001
        """
        import dataclasses
        import warnings

        from flexjoint.errors import DoubtfulSettingWarning

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DoubtfulSettingWarning)
            new = dataclasses.replace(self, sample_time=sample_time)  # type: ignore[type-var]
        if self.interface is not None:
            object.__setattr__(new, "interface", self.interface)
        return new

    # -- the measurement/actuation chain (issue 27; flexjoint.control.interface) ----------
    #: None: the ideal chain; a DigitalInterface set by :meth:`with_interface` (an instance
    #: attribute, not a gain: kept by :meth:`with_sample_time`, recorded by :meth:`to_dict`)
    interface = None

    def with_interface(self, interface=None, /, **fields) -> Controller:
        """The same law with a measurement/actuation chain: a
        :class:`~flexjoint.control.interface.DigitalInterface` or its fields (``None`` and no
        fields: the ideal chain); ``simulate()`` then runs the ``"digital"`` backend.

        Parameters
        ----------
        interface : DigitalInterface, optional
            The chain (positional only); or give its fields instead.
        **fields
            Fields of a new ``DigitalInterface`` (``delay_samples``, ``motor_counts``,
            ``noise_std`` [rad], ``torque_limit`` [N·m], ...).

        Returns
        -------
        Controller
            A copy with that ``interface``; ``self`` is unchanged.

        Raises
        ------
        InvalidParameterError
            Both an interface and fields, or an interface of another type.

        Examples
        --------
        >>> import flexjoint as fj
        >>> ctrl = fj.FiniteTimeNTSMC().with_interface(delay_samples=2)
        >>> ctrl.interface.delay_samples, fj.FiniteTimeNTSMC().interface is None
        (2, True)
        """
        import copy

        from flexjoint.control.interface import DigitalInterface

        if interface is None:
            interface = DigitalInterface(**fields) if fields else None
        elif fields or not isinstance(interface, DigitalInterface):
            raise InvalidParameterError(
                f"with_interface takes a DigitalInterface or its fields, got {interface!r}")
        new = copy.copy(self)
        object.__setattr__(new, "interface", interface)
        return new

    # -- public API -------------------------------------------------------------------------
    def evaluate(self, t, e1, e2, phi, z=None) -> ControlOutput:
        """Control input, internal-state derivative and signals for the error system.

        Parameters
        ----------
        t : float
            Time [s].
        e1, e2, phi : array_like (..., n), broadcastable
            Tracking error [rad], its rate [rad/s] and φ [rad/s²] (:func:`error_system`).
        z : array_like (..., n_states), optional
            Internal states (per element of ``e1``); zeros if omitted.

        Returns
        -------
        ControlOutput

        Examples
        --------
        >>> import flexjoint as fj
        >>> out = fj.FiniteTimeNTSMC().evaluate(0.0, e1=[0.0, 0.1], e2=0.0, phi=0.0)
        >>> out.u.shape, out.z_dot.shape                  # u [N·m] per element, z per state
        ((2,), (2, 1))
        """
        e1 = check_array("e1", e1)
        e2 = check_array("e2", e2)
        phi = check_array("phi", phi)
        try:
            shape = np.broadcast_shapes(e1.shape, e2.shape, phi.shape)
        except ValueError:
            raise InvalidParameterError(
                f"e1 {e1.shape}, e2 {e2.shape} and phi {phi.shape} do not broadcast") from None
        if z is None:
            z = np.zeros((*shape, self.n_states))
        else:
            z = check_array("z", z)
            if z.shape != (*shape, self.n_states):
                raise InvalidParameterError(
                    f"z must have shape {(*shape, self.n_states)} for {type(self).__name__}, "
                    f"got {z.shape}")
        u, z_dot, sig = self.law(t, e1, e2, phi, z)
        return ControlOutput(
            u=np.broadcast_to(u, shape).copy(),
            z_dot=np.broadcast_to(z_dot, (*shape, self.n_states)).copy(),
            signals={k: np.broadcast_to(v, shape).copy() for k, v in sig.items()},
        )

    def evaluate_state(self, t, x, ref, z=None, *, model) -> ControlOutput:
        """Evaluate from the plant state: error system of ``model``, then :meth:`evaluate`.

        Parameters
        ----------
        t : float
            Time [s].
        x : array_like (..., 4n)
            Plant state (q, q̇, θ, θ̇) [rad, rad/s].
        ref : array_like (3, ..., n)
            Motor reference and two derivatives; for a single joint also ``(3, ...)``
            (no joint axis), and then the outputs have no joint axis either (``u`` of shape
            ``x.shape[:-1]``, ``z_dot`` ``(..., n_states)``).
        z : array_like, optional
            Internal states (``(..., n, n_states)``; single joint ``(..., n_states)``).
        model : JointParams or Plant
            The controller's model.

        Returns
        -------
        ControlOutput
            As :meth:`evaluate`.

        Examples
        --------
        >>> import flexjoint as fj
        >>> ctrl = fj.FiniteTimeNTSMC()
        >>> out = ctrl.evaluate_state(0.0, [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0],
        ...                           model=fj.JointParams.paper())
        >>> float(abs(out.u)), out.z_dot.tolist()        # at rest on the reference
        (0.0, [0.0])
        """
        from flexjoint.models.plant import as_plant

        m = as_plant(model, name="model")
        n = m.n_joints
        x = check_array("x", x, shape_last=4 * n)
        ref = check_array("ref", ref)
        if ref.ndim == 0 or ref.shape[0] != 3:
            raise InvalidParameterError(
                f"ref must have shape (3, ...) = (r, ṙ, r̈), got shape {ref.shape}")
        squeeze = n == 1 and (ref.ndim == 1 or ref.shape[-1] != 1 or ref.ndim - 1 < x.ndim)
        if squeeze:
            ref = ref[..., None]
            if z is not None:
                z = np.asarray(z, dtype=float)[..., None, :]
        try:
            np.broadcast_shapes(ref.shape[1:], (*x.shape[:-1], n))
        except ValueError:
            raise InvalidParameterError(
                f"ref shape {ref.shape} does not broadcast with x shape {x.shape}") from None
        e1, e2, ph = error_system(m, x, ref)
        out = self.evaluate(t, e1, e2, ph, z)
        if squeeze:
            return ControlOutput(u=out.u[..., 0], z_dot=out.z_dot[..., 0, :],
                                 signals={k: v[..., 0] for k, v in out.signals.items()})
        return out

    def law(self, t, e1, e2, phi, z):
        """Hot path of the simulation backends (no validation): ``(u, z_dot, signals)``.

        ``e1, e2, phi`` (..., n); ``z`` (..., n, n_states).

        Parameters
        ----------
        t : float
            Time [s].
        e1, e2, phi : numpy.ndarray
            Tracking error [rad], its rate [rad/s] and φ [rad/s²], ``(..., n)``.
        z : numpy.ndarray
            Internal states, ``(..., n, n_states)``.

        Returns
        -------
        tuple
            ``u`` [N·m] ``(..., n)``, ``z_dot`` ``(..., n, n_states)`` and a dict of
            signals (e.g. the sliding variable ``s`` [rad/s]).

        Examples
        --------
        >>> import numpy as np
        >>> import flexjoint as fj
        >>> zero = np.zeros(1)
        >>> u, z_dot, signals = fj.FiniteTimeNTSMC().law(0.0, zero, zero, zero, np.zeros((1, 1)))
        >>> float(abs(u[0])), sorted(signals)
        (0.0, ['s'])
        """
        return self._law(t, e1, e2, phi, z)

    def initial_state(self, e1_0) -> np.ndarray:
        """Initial internal states ``z(0)`` (shape ``(*e1_0.shape, n_states)``); zeros.

        Parameters
        ----------
        e1_0 : array_like
            Initial tracking error [rad] (only its shape is used here).

        Returns
        -------
        numpy.ndarray
            Shape ``(*e1_0.shape, n_states)``.

        Examples
        --------
        >>> import flexjoint as fj
        >>> fj.FiniteTimeNTSMC().initial_state([0.1, 0.2]).shape
        (2, 1)
        """
        return np.zeros((*np.shape(e1_0), self.n_states))

    def gains(self) -> dict[str, Any]:
        """The controller's parameters as a plain dict (field name -> value).

        Returns
        -------
        dict
            Every field (gains in their SI units, ``sample_time`` [s]).

        Examples
        --------
        >>> import flexjoint as fj
        >>> g = fj.FiniteTimeNTSMC().gains()
        >>> g["q1"], g["kappa1"], g["sample_time"]
        (70.0, 3.0, 0.0005)
        """
        return asdict(self)  # type: ignore[call-overload]

    def to_dict(self) -> dict[str, Any]:
        """Gains, the controller type and its ``sample_time`` [s] (JSON-friendly).

        Returns
        -------
        dict
            ``type`` (the controller's name), every gain, ``sample_time`` [s] and, with an
            interface, ``interface``; :meth:`from_dict` reads it back.

        Examples
        --------
        >>> import flexjoint as fj
        >>> d = fj.FiniteTimeNTSMC().to_dict()
        >>> d["type"], d["sample_time"]                                    # [s]
        ('finite-time', 0.0005)
        """
        d = {"type": self.name, **self.gains(), "sample_time": float(self.sample_time)}
        if self.interface is not None:
            d["interface"] = self.interface.to_dict()
        return d

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Controller:
        """Build from a dict of gains (unknown keys rejected by name).

        Parameters
        ----------
        data : dict
            Gains by field name (a ``type`` key is ignored); missing gains take their
            defaults.

        Returns
        -------
        Controller
            An instance of the class it is called on.

        Raises
        ------
        UnknownOptionError
            An unknown gain name (the message suggests the closest one).

        Examples
        --------
        >>> import flexjoint as fj
        >>> fj.FiniteTimeNTSMC.from_dict({"type": "finite-time", "q1": 50.0}).q1
        50.0
        """
        data = {k: v for k, v in data.items() if k != "type"}
        reject_unknown(data, [f.name for f in fields(cls)],  # type: ignore[arg-type]
                       context=f"{cls.__name__} gains")
        return cls(**data)

    # -- implementation hook ----------------------------------------------------------------
    @abstractmethod
    def _law(self, t, e1, e2, phi, z):
        """Return ``(u, z_dot, signals)`` for arrays ``(..., n)`` (no validation: hot path)."""


def stack_controllers(controllers) -> Controller:
    """One controller object evaluating a batch of same-type controllers at once.

    Every numeric attribute (gains and derived constants) becomes an array of shape ``(B, 1)``
    that broadcasts against error arrays ``(B, n)``; string attributes (e.g. the ``fe1`` form)
    must agree. Used by the simulation driver for a sequence of controllers; the result
    bypasses validation (each member was validated) and is private.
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
        if key == "interface":      # the chain (not a gain): the numpy backends refuse it
            object.__setattr__(obj, key, val)
            continue
        vals = [vars(c)[key] for c in controllers]
        if isinstance(val, str):
            if any(v != val for v in vals):
                raise InvalidParameterError(
                    f"controllers in one batch must share {key!r}, got {sorted(set(vals))}"
                )
            object.__setattr__(obj, key, val)
        else:
            object.__setattr__(obj, key, np.array(vals, dtype=float)[:, None])
    return obj
