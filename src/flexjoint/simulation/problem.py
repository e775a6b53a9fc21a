"""The validated simulation problem: what every backend receives.

:func:`build_problem` is the one argument check of :func:`flexjoint.simulate` (one run or
a batch: sequences of plants, controllers, plans, disturbances, ``x0`` rows); a
:class:`SimulationProblem` holds the true
plant, the controller's model, the (stacked) controller, the motor reference, the
disturbances, the time grid, the initial state and the solver options.

Layout: state ``y = (x, z)`` with the plant state ``x`` (..., 4n) = (q, q̇, θ, θ̇) and the
controller states ``z`` (..., n·n_states) (joint-major); per-joint arrays ``(..., n)``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flexjoint.control.base import Controller, stack_controllers
from flexjoint.control.error_system import error_system
from flexjoint.errors import (
    InvalidParameterError,
    SimulationDivergedError,
    check_array,
    check_bounds,
    check_int,
    check_positive,
    reject_unknown,
)
from flexjoint.models.disturbance import Disturbance, DisturbanceBatch
from flexjoint.models.params import JointParams, JointParamsBatch
from flexjoint.models.plant import FlexibleJoint, Plant, as_plant
from flexjoint.trajectories.base import Trajectory

__all__ = [
    "SimulationProblem",
    "SolverOptions",
    "build_problem",
    "FEEDFORWARD",
    "INITIAL_CONDITIONS",
    "static_link_angle",
]

#: what the motor tracks (``feedforward=``)
FEEDFORWARD = {
    "none": "theta_ref = the plan (eq. 3, §4.2): the motor tracks the plan itself",
    "static": "theta_ref = static_motor_angle(plan) = plan + K^-1 g(plan) (eq. 18 feed-forward: "
              "the link replaced by the plan)",
    "measured": "theta_ref = plan + K^-1 g(q) with the measured link angle q (eq. 18 itself; "
                "derivatives from the measured q_dot and the model's q_ddot; single joint)",
}

#: readings of the initial condition (``initial_condition=``)
INITIAL_CONDITIONS = {
    "rest_at_zero": "plant at rest at 0 rad (x0 = 0; an arm's links at 0 held by the motors "
                    "at their static angles), so e1(0) = reference(0) (the paper's 'initial "
                    "value of the trajectory' read as the initial tracking error)",
    "on_reference": "motor at rest on the reference start (e1(0) = 0), link at its static "
                    "equilibrium for that motor angle",
}


@dataclass(frozen=True)
class SolverOptions:
    """Options of the integration backends (one documented mapping; unknown keys rejected).

    Attributes
    ----------
    dt : float
        Fixed step [s] of the fixed-step backends; output spacing of the adaptive ones.
    rtol, atol : float
        Tolerances of the adaptive backends.
    max_steps : int
        Step budget of the adaptive compiled backends (status ``max_steps`` beyond it).
    n_threads : int or None
        Threads of the compiled batch kernels (None: numba's default).
    scipy_method : str
        Method of the ``"scipy"`` backend (:func:`scipy.integrate.solve_ivp`).
    max_abs_state : float
        Divergence bound on every state.
    save_every : int
        Keep every ``save_every``-th step of the grid (the last one always).
    error_norm : {"hairer", "rms5"}
        Error estimate of ``"dop853-compiled"`` (ignored by the other backends):
        ``"hairer"`` (default) Hairer's combined 5th/3rd-order estimate, as scipy's DOP853;
        ``"rms5"`` the mixed RMS norm of the embedded 5th-order estimate alone (robust at a
        zero crossing of the sliding variable; what ``solver="auto"`` uses).
    """

    dt: float = 1e-4
    rtol: float = 1e-10
    atol: float = 1e-12
    max_steps: int = 1_000_000
    n_threads: int | None = None
    scipy_method: str = "DOP853"
    max_abs_state: float = 1e6
    save_every: int = 1
    error_norm: str = "hairer"

    KEYS = ("dt", "rtol", "atol", "max_steps", "n_threads", "scipy_method", "max_abs_state",
            "save_every", "error_norm")
    ERROR_NORMS = ("hairer", "rms5")

    @classmethod
    def from_mapping(cls, options: Mapping[str, Any] | None, **given) -> SolverOptions:
        if not options and all(v is None for v in given.values()):
            return _default_options()      # nothing given: the (validated) defaults
        data = dict(options or {})
        reject_unknown(data, cls.KEYS, context="simulate() options")
        for k, v in given.items():
            if v is not None:
                if k in data:
                    raise InvalidParameterError(
                        f"{k} given twice (as a keyword and in options=); pass it once")
                data[k] = v
        o = cls(**data)
        object.__setattr__(o, "dt", check_positive("dt", o.dt, unit="s"))
        object.__setattr__(o, "rtol", check_positive("rtol", o.rtol))
        object.__setattr__(o, "atol", check_positive("atol", o.atol))
        object.__setattr__(o, "max_abs_state", check_positive("max_abs_state",
                                                              o.max_abs_state))
        object.__setattr__(o, "max_steps", check_int("max_steps", o.max_steps, minimum=1))
        object.__setattr__(o, "save_every", check_int("save_every", o.save_every, minimum=1))
        if o.n_threads is not None:
            object.__setattr__(o, "n_threads", check_int("n_threads", o.n_threads, minimum=1))
        if not isinstance(o.scipy_method, str):
            raise InvalidParameterError(
                f"scipy_method must be a string, got {o.scipy_method!r}; use e.g. 'DOP853'")
        if o.error_norm not in cls.ERROR_NORMS:
            raise InvalidParameterError(
                f"error_norm must be one of {', '.join(map(repr, cls.ERROR_NORMS))}, got "
                f"{o.error_norm!r}")
        if o.scipy_method not in SCIPY_METHODS:
            raise InvalidParameterError(
                f"scipy_method must be one of {', '.join(map(repr, SCIPY_METHODS))}, got "
                f"{o.scipy_method!r}")
        return o

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.KEYS}


#: the methods of :func:`scipy.integrate.solve_ivp` (``scipy.integrate._ivp.ivp.METHODS``,
#: tested equal; a constant so that validating options does not import scipy.integrate,
#: 0.5 s of every command's start-up)
SCIPY_METHODS = ("RK23", "RK45", "DOP853", "Radau", "BDF", "LSODA")


@functools.cache
def _default_options() -> SolverOptions:
    """The default :class:`SolverOptions` (one frozen instance, validated once)."""
    return SolverOptions.from_mapping({"dt": SolverOptions.dt})


class _Reference:
    """Motor reference ``(r, ṙ, r̈)`` of shape ``(3, *np.shape(t), *batch, n)``."""

    def __init__(self, trajectories: tuple[Trajectory, ...], batched: bool, static: bool,
                 model: Plant, n: int):
        self.trajectories = trajectories
        self.batched = batched
        self.static = static
        self.model = model
        self.n = n

    def __call__(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        rs = [tr.evaluate(t, order=2) for tr in self.trajectories]
        if self.batched:
            r = np.stack(rs, axis=-1)
        else:
            r = rs[0]
        if self.n == 1:
            r = r[..., None]
        if self.static:
            r = self.model.static_motor_reference(r)
        return r


def static_link_angle(theta, params: JointParams | Sequence[JointParams]):
    """Link angle at rest for motor angle ϑ: η with ``K(ϑ − η) = Mgl sin η`` (Newton).

    Parameters
    ----------
    theta : array_like
        Motor angle(s) [rad].
    params : JointParams or sequence of JointParams
        One plant, or one per element of ``theta`` (last axis).
    """
    plant = FlexibleJoint(params)
    theta = np.asarray(theta, dtype=float)
    if plant.batched:
        return plant.static_link_angle(theta[..., None])[..., 0]
    return plant.static_link_angle(theta)


def _generic_static_link_angle(plant: Plant, theta: np.ndarray) -> np.ndarray:
    """q with ``static_motor_angle(q) = θ`` (Newton, finite-difference Jacobian)."""
    if hasattr(plant, "static_link_angle"):
        return plant.static_link_angle(theta)
    q = np.array(theta, dtype=float)
    n = q.shape[-1]
    for _ in range(30):
        f = plant.static_motor_angle(q) - theta
        if np.max(np.abs(f)) < 1e-14:
            break
        J = np.empty((*q.shape, n))
        h = 1e-7
        for j in range(n):
            dq = np.zeros(n)
            dq[j] = h
            J[..., :, j] = (plant.static_motor_angle(q + dq) - plant.static_motor_angle(q - dq)
                            ) / (2 * h)
        q = q - np.linalg.solve(J, f[..., None])[..., 0]
    return q


@dataclass(frozen=True, eq=False)
class SimulationProblem:
    """Everything a backend needs (validated). Times in s, angles in rad.

    Attributes
    ----------
    plant : Plant
        The true plant integrated (a batched :class:`FlexibleJoint` for per-run plants).
    model : Plant
        The controller's model (φ, ``τ = −B u``, eq. 18); a batched
        :class:`FlexibleJoint` for one model per run.
    controller : Controller
        The (possibly stacked) controller; ``controllers`` holds the per-batch originals.
    reference : callable
        ``reference(t) -> (3, *shape(t), *batch, n)`` motor reference.
    trajectories : tuple of Trajectory
        The plans (one, or one per batch member).
    feedforward : {"none", "static", "measured"}
        See :data:`FEEDFORWARD`.
    disturbances : tuple of Disturbance, or DisturbanceBatch
        One (shared) or one per batch member (a :class:`~flexjoint.models.disturbance.
        DisturbanceBatch`: their columns); applied on every joint.
    t0, t1, dt : float
        Time span and the fixed step (``dt = (t1 - t0)/n_steps`` exactly).
    n_steps : int
    y0 : ndarray ``(*batch, 4n + n·n_states)``
    batch_shape : tuple of int
    options : SolverOptions
    on_failure : {"raise", "flag"}
    """

    plant: Plant
    model: Plant
    controller: Controller
    controllers: tuple[Controller, ...]
    reference: Callable[[Any], np.ndarray]
    trajectories: tuple[Trajectory, ...]
    feedforward: str
    disturbances: tuple[Disturbance, ...]
    t0: float
    t1: float
    dt: float
    n_steps: int
    y0: np.ndarray
    batch_shape: tuple[int, ...]
    options: SolverOptions
    on_failure: str = "raise"
    initial_condition: str = "rest_at_zero"
    extra: dict[str, Any] = field(default_factory=dict)
    #: sample time T_s [s] of the (digital) controller (0: the continuous loop) and the
    #: RK4 substeps per sample (dt = T_s / substeps); set by :func:`flexjoint.simulate`
    sample_time: float = 0.0
    substeps: int = 1
    #: ``simulate(..., reduce=...)``: the :class:`~flexjoint.simulation.reduce.Reduce` spec
    #: a backend that :meth:`~flexjoint.simulation.registry.Backend.reduces` folds in its
    #: kernel (None: keep the histories)
    reduce: Any = None
    #: flat batch indices a reducing backend runs (None: every run); the driver's fallback
    #: re-runs only the runs whose adaptive step collapsed
    runs: Any = None

    # -- sizes -------------------------------------------------------------------------------
    @property
    def n_joints(self) -> int:
        return self.plant.n_joints

    @property
    def n_states(self) -> int:
        """Controller states per joint."""
        return self.controller.n_states

    @property
    def save_every(self) -> int:
        return self.options.save_every

    @property
    def rtol(self) -> float:
        return self.options.rtol

    @property
    def atol(self) -> float:
        return self.options.atol

    @property
    def max_abs_state(self) -> float:
        return self.options.max_abs_state

    # -- single-joint views (compiled single-link backends) -----------------------------------
    @property
    def params(self) -> JointParams | None:
        """The model's :class:`JointParams` (single joint), else None."""
        m = self.model
        return m.params[0] if isinstance(m, FlexibleJoint) and not m.batched else None

    @property
    def models(self) -> tuple[JointParams, ...]:
        """The controller's single-joint models: one, or one per run (a sequence given as
        ``model=``); empty for other plants."""
        return self.model.params if isinstance(self.model, FlexibleJoint) else ()

    @property
    def plants(self) -> tuple[JointParams, ...]:
        """True single-joint plants (one, or one per batch member); empty for other plants."""
        return self.plant.params if isinstance(self.plant, FlexibleJoint) else ()

    @property
    def disturbance(self) -> Disturbance:
        return self.disturbances[0]

    @property
    def disturbance_is_zero(self) -> bool:
        if isinstance(self.disturbances, DisturbanceBatch):
            return self.disturbances.is_zero
        return all(d.is_zero for d in self.disturbances)

    def disturbance_values(self, t) -> np.ndarray:
        """``d(t)`` [N·m]: shape ``t.shape`` (shared) or ``(*t.shape, B)`` (per run)."""
        if len(self.disturbances) == 1:
            return np.asarray(self.disturbances[0](t), dtype=float)
        return np.stack([np.asarray(d(t), dtype=float) for d in self.disturbances], axis=-1)

    def joint_disturbance(self, t) -> np.ndarray:
        """``d(t)`` broadcast over joints: ``(*t.shape, [B,] 1)`` (0-d arrays for t scalar)."""
        return self.disturbance_values(t)[..., None]

    # -- the closed loop -----------------------------------------------------------------------
    def command(self, x, ref) -> np.ndarray:
        """Motor reference the controller tracks, from the plan reference ``ref`` (3, ..., n)."""
        if self.feedforward == "measured":
            return self.model.measured_motor_command(x, ref)
        return ref

    def split(self, y):
        """``(x (..., 4n), z (..., n, n_states))`` views of a combined state."""
        n = self.n_joints
        return y[..., :4 * n], y[..., 4 * n:].reshape((*y.shape[:-1], n, self.n_states))

    def control(self, t, x, z, ref):
        """``(u, tau, z_dot, signals)`` of the controller at state ``(x, z)``."""
        e1, e2, ph = error_system(self.model, x, self.command(x, ref))
        _K, B = self.model.motor_model()
        if x.ndim == 1 and e1.shape == (1,) and B.shape == (1,):
            # one run of one joint: the law on numpy scalars (~20x cheaper than 1-element
            # arrays, and the same scalar libm arithmetic as the compiled kernels)
            u, zd, sig = self.controller.law(t, e1[0], e2[0], ph[0], z[0])
            # back to the joint axis (1,): a law with per-joint gain arrays (shape (1,))
            # already returns it from scalar errors, a scalar law returns scalars
            u = np.reshape(u, (1,))
            zd = np.reshape(zd, (1, -1))
            sig = {k: np.reshape(v, (1,)) for k, v in sig.items()}
            return u, -B * u, zd, sig
        u, zd, sig = self.controller.law(t, e1, e2, ph, z)
        return u, -B * u, zd, sig

    def plant_rhs(self, x, tau, d) -> np.ndarray:
        """``dx/dt`` of the true plant for state ``x`` (..., 4n), torque ``tau`` (..., n)."""
        return self.plant.dynamics(0.0, x, tau, d)

    def rhs(self, t, y, ref, d) -> np.ndarray:
        """``dy/dt`` for combined state ``y`` ``(*batch, 4n + n·n_states)``, ``ref``
        ``(3, *batch, n)``, joint disturbance ``d`` (broadcastable to ``(*batch, n)``)."""
        x, z = self.split(y)
        _u, tau, zd, _sig = self.control(t, x, z, ref)
        dx = self.plant_rhs(x, tau, d)
        if not self.n_states:
            return dx
        zd = np.broadcast_to(zd, (*dx.shape[:-1], *z.shape[-2:]))
        return np.concatenate([dx, zd.reshape((*dx.shape[:-1], -1))], axis=-1)

    # -- grid ------------------------------------------------------------------------------------
    def save_indices(self) -> np.ndarray:
        """Step indices saved: 0, save_every, ..., and always the last step."""
        idx = np.arange(0, self.n_steps + 1, self.save_every)
        if idx[-1] != self.n_steps:
            idx = np.append(idx, self.n_steps)
        return idx

    def save_times(self) -> np.ndarray:
        return self.t0 + self.save_indices() * self.dt

    def state_name(self, comp: int) -> str:
        n = self.n_joints
        names = ("eta", "eta_dot", "theta", "theta_dot") if n == 1 else (
            "q", "q_dot", "theta", "theta_dot")
        if comp < 4 * n:
            block, j = divmod(comp, n)
            return names[block] if n == 1 else f"{names[block]}[{j}]"
        return f"controller state z[{comp - 4 * n}]"

    def diverged(self, t: float, y: np.ndarray) -> SimulationDivergedError:
        """Build the error for the first offending entry of ``y`` at time ``t``."""
        bad = ~(np.abs(y) <= self.max_abs_state)
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        name = self.state_name(idx[-1])
        where = f" (batch element {idx[:-1]})" if idx[:-1] else ""
        val = y[idx]
        kind = "non-finite" if not np.isfinite(val) else f"|{name}| > max_abs_state"
        return SimulationDivergedError(
            f"simulation diverged at t={t:.6g} s: {kind} {name}={val!r}{where}; "
            f"reduce dt (now {self.dt:g} s), use method='scipy' to cross-check, or choose "
            "gentler gains",
            time=float(t), quantity=name,
        )


def fastest_mode(plant, q=None) -> float:
    """Upper bound of the fastest linearised mode of ``plant`` [rad/s] at link angles ``q``.

    Single joint (JointParams, a sequence of them, or a FlexibleJoint): the two-mass mode
    ``√(K (1/J_l + 1/J_m))`` (the largest over a batch). Arm: ``√(λ_max(M(q)⁻¹K) +
    max K/B)`` (Weyl: the spring between link inertia M and motor inertia B). What
    :func:`flexjoint.simulate` resolves with its RK4 substeps (``ω·dt <= 0.1``) and what the
    CLI compares with the Nyquist frequency of the controller's sample rate.
    """
    if isinstance(plant, JointParams):
        plant = (plant,)
    if isinstance(plant, FlexibleJoint):
        plant = plant.params
    if isinstance(plant, JointParamsBatch):        # the same arithmetic, over the columns
        return float(np.max(np.sqrt(plant.K * (1.0 / plant.J_l + 1.0 / plant.J_m))))
    if isinstance(plant, (tuple, list)) and all(isinstance(p, JointParams) for p in plant):
        return float(max(math.sqrt(p.K * (1.0 / p.J_l + 1.0 / p.J_m)) for p in plant))
    if hasattr(plant, "arms"):                     # an ArmBatch: its fastest arm
        return float(max(fastest_mode(a, q) for a in plant.arms))
    K = np.asarray(plant.K, dtype=float)
    B = np.asarray(plant.B, dtype=float)
    n = K.size
    qq = np.zeros(n) if q is None else np.asarray(q, dtype=float)[:n]
    M = np.asarray(plant.links.mass_matrix(qq), dtype=float)
    lam = float(np.max(np.real(np.linalg.eigvals(np.linalg.solve(M, np.diag(K))))))
    return float(math.sqrt(max(lam, 0.0) + float(np.max(K / B))))


def nyquist_note(plant, sample_time: float, q=None) -> str | None:
    """A one-line note when the plant's fastest mode is near (>= half) or above the Nyquist
    frequency ``1/(2 T_s)`` of the controller's sample rate, else None (also for T_s = 0)."""
    if not sample_time > 0.0:
        return None
    f_mode = fastest_mode(plant, q) / (2.0 * math.pi)
    f_nyq = 0.5 / sample_time
    if f_mode < 0.5 * f_nyq:
        return None
    where = "above" if f_mode >= f_nyq else "near"
    return (f"the plant's fastest mode ({f_mode:.4g} Hz) is {where} the Nyquist frequency "
            f"({f_nyq:.4g} Hz) of the {1.0 / sample_time:.4g} Hz controller (sample time "
            f"{sample_time:g} s): the sampled loop cannot control that mode well; raise the "
            "rate (--sample-time) or expect its vibration")


#: RK4 resolution of the plant between samples: ``ω_max · dt <= RK4_OMEGA_DT``
RK4_OMEGA_DT = 0.1


def substeps_for(sample_time: float, omega: float, dt_max: float | None = None) -> int:
    """RK4 substeps per sample: ``m = max(1, ⌈ω·T_s/0.1⌉, ⌈T_s/dt_max⌉)`` (``dt = T_s/m``)."""
    m = max(1, math.ceil(omega * sample_time / RK4_OMEGA_DT - 1e-9))
    if dt_max is not None:
        m = max(m, math.ceil(sample_time / dt_max - 1e-9))
    return int(m)


# ---------------------------------------------------------------------------------------------
# validation
# ---------------------------------------------------------------------------------------------
#: the shared "no disturbance" (immutable: read-only arrays, frozen dataclass)
_NO_DISTURBANCE = Disturbance.none()

#: r(t0) of recently used single plans (id -> (trajectory, t0, value)); the plans are
#: immutable, the entry keeps the object alive so its id is not reused
_START_CACHE: dict[int, tuple[Trajectory, float, np.ndarray]] = {}


def _reference_at_start(ref: _Reference, t0: float) -> np.ndarray:
    """``ref(t0)``, cached for one plan tracked as such (the hot path of a single run)."""
    if ref.batched or ref.static or len(ref.trajectories) != 1:
        return ref(np.float64(t0))
    tr = ref.trajectories[0]
    hit = _START_CACHE.get(id(tr))
    if hit is not None and hit[0] is tr and hit[1] == t0:
        return hit[2].copy()
    r0 = ref(np.float64(t0))
    if len(_START_CACHE) >= 64:
        _START_CACHE.clear()
    _START_CACHE[id(tr)] = (tr, t0, r0.copy())
    return r0


def _as_batch(name: str, value, cls, hint: str) -> tuple[tuple, bool]:
    """``(items, batched)`` for one object or a non-empty sequence of them."""
    if isinstance(value, cls):
        return (value,), False
    if isinstance(value, DisturbanceBatch) and cls is Disturbance:
        return value, True                          # columns: items built on demand only
    if isinstance(value, Sequence) and not isinstance(value, str) and len(value) > 0 and all(
            isinstance(v, cls) for v in value):
        return tuple(value), True
    raise InvalidParameterError(
        f"{name} must be a {cls.__name__} or a non-empty sequence of them, got "
        f"{type(value).__name__}; {hint}"
    )


def _all_equal(params) -> bool:
    """Whether a batch of plants (a sequence of JointParams, or their columns) is one plant."""
    if isinstance(params, JointParamsBatch):
        return params.all_equal()
    return all(p == params[0] for p in params)


def build_problem(plant, controller, reference, t_span, *, model=None, x0=None,
                  initial_condition: str | None = None, feedforward: str = "none",
                  disturbance=None, options: SolverOptions,
                  on_failure: str = "raise") -> SimulationProblem:
    """Validate the arguments of :func:`flexjoint.simulate` into a :class:`SimulationProblem`."""
    # plants: true plant (maybe a batch of JointParams) and the controller's model
    plant_batched = (not isinstance(plant, JointParams) and isinstance(plant, Sequence)
                     and not isinstance(plant, str))
    true = as_plant(plant, name="plant")
    if plant_batched and len(true) == 1 and isinstance(true, FlexibleJoint):
        true = FlexibleJoint(true.params)           # a 1-sequence: a batch of one
    if model is None:
        mdl = FlexibleJoint(true.params[0]) if isinstance(true, FlexibleJoint) else true
        if isinstance(true, FlexibleJoint) and true.batched:
            # the controller's model of a batch of plants defaults to the first one only if
            # they are all equal; otherwise the model must be given
            if not _all_equal(true.params):
                raise InvalidParameterError(
                    "plant is a sequence of different JointParams: pass the controller's "
                    "model explicitly (model=JointParams.paper(), the nominal plant; or "
                    "model=the same sequence: each run's controller knows its plant)")
    else:
        mdl = as_plant(model, name="model")
        if isinstance(mdl, FlexibleJoint) and mdl.batched and len(mdl) == 1:
            mdl = FlexibleJoint(mdl.params[0])          # a 1-sequence: one model
    # a sequence of models: one controller model per run (single joint)
    model_batched = isinstance(mdl, FlexibleJoint) and mdl.batched
    if model_batched and not isinstance(true, FlexibleJoint):
        raise InvalidParameterError(
            f"a sequence of models is one controller model per single-joint run; for "
            f"{type(true).__name__} pass one model")
    n = true.n_joints
    if mdl.n_joints != n:
        raise InvalidParameterError(
            f"model has {mdl.n_joints} joints but the plant has {n}; give a model of the "
            "same arm")
    # controllers
    if isinstance(controller, Controller):
        ctrls: tuple[Controller, ...] = (controller,)
        ctrl_batched = False
    elif isinstance(controller, Sequence) and controller and all(
            isinstance(c, Controller) for c in controller):
        ctrls = tuple(controller)
        ctrl_batched = True
    else:
        raise InvalidParameterError(
            f"controller must be a Controller or a sequence of them, got "
            f"{type(controller).__name__}; use FixedTimeNTSMC() or FiniteTimeNTSMC()"
        )
    # references
    if isinstance(reference, Trajectory):
        trajs: tuple[Trajectory, ...] = (reference,)
        ref_batched = False
    elif isinstance(reference, Sequence) and reference and all(
            isinstance(r, Trajectory) for r in reference):
        trajs = tuple(reference)
        ref_batched = True
    elif n > 1 and hasattr(reference, "evaluate") and hasattr(reference, "t_f"):
        trajs = (reference,)                        # a joint-space plan: (3, *t, n)
        ref_batched = False
    else:
        raise InvalidParameterError(
            f"reference must be a Trajectory or a sequence of them, got "
            f"{type(reference).__name__}; use e.g. HOTP(4.2146e-3, 2.928, start, end)"
        )
    if n > 1 and ref_batched:
        raise InvalidParameterError(
            "a sequence of references is a batch of single-joint runs; for an arm pass one "
            "joint-space plan (evaluate(t, order) -> (order+1, *t.shape, n))")
    t0, t1 = check_bounds("t_span", t_span, unit="s")
    dt = options.dt
    if dt > t1 - t0:
        raise InvalidParameterError(
            f"dt must be <= the span t_span[1] - t_span[0] = {t1 - t0!r} s, got {dt!r} s"
        )
    ratio = (t1 - t0) / dt
    if not math.isfinite(ratio):
        raise InvalidParameterError(
            f"dt={dt!r} s is too small for the span {t1 - t0!r} s (the step count overflows); "
            "increase dt")
    n_steps = int(math.ceil(ratio - 1e-9))
    dt_eff = (t1 - t0) / n_steps
    resolution = float(np.spacing(max(abs(t0), abs(t1))))
    if dt_eff < 1e3 * resolution:
        raise InvalidParameterError(
            f"t_span={t_span!r} s with dt={dt_eff!r} s: the step is below 1000 ulp of the time "
            f"({resolution:.3g} s at t = {max(abs(t0), abs(t1)):.3g} s), so times would round; "
            "shift the span to start near 0 (the plant is time invariant) or increase dt")
    if disturbance is None:
        dists: tuple[Disturbance, ...] = (_NO_DISTURBANCE,)
        dist_batched = False
    else:
        dists, dist_batched = _as_batch("disturbance", disturbance, Disturbance,
                                        "use e.g. Disturbance.step(1.0) or None")
    if feedforward not in FEEDFORWARD:
        raise InvalidParameterError(
            f"feedforward must be one of {', '.join(map(repr, FEEDFORWARD))}, got "
            f"{feedforward!r}")
    if feedforward == "measured" and not hasattr(mdl, "measured_motor_command"):
        raise InvalidParameterError(
            f"feedforward='measured' is implemented for the single joint only; use "
            f"'static' or 'none' for {type(mdl).__name__}")
    if feedforward == "static" and not hasattr(mdl, "static_motor_reference"):
        raise InvalidParameterError(
            f"feedforward='static' needs {type(mdl).__name__}.static_motor_reference")
    if model_batched and feedforward != "none":
        raise InvalidParameterError(
            f"feedforward={feedforward!r} takes one controller model, got a sequence of "
            f"{len(mdl)}; pass one model, or feedforward='none'")
    if on_failure not in ("raise", "flag"):
        raise InvalidParameterError(f"on_failure must be 'raise' or 'flag', got {on_failure!r}")
    # batch shape
    sizes = []
    if ctrl_batched:
        sizes.append(len(ctrls))
    if ref_batched:
        sizes.append(len(trajs))
    if plant_batched:
        sizes.append(len(true))
    if dist_batched:
        sizes.append(len(dists))
    if model_batched:
        sizes.append(len(mdl))
    if x0 is not None and initial_condition is not None:
        raise InvalidParameterError(
            "give either x0 (an explicit state) or initial_condition (a reading), not both")
    if x0 is None:
        reading = initial_condition or "rest_at_zero"
        if reading not in INITIAL_CONDITIONS:
            raise InvalidParameterError(
                f"initial_condition must be one of {', '.join(map(repr, INITIAL_CONDITIONS))}"
                f", got {reading!r}")
        x0_arr = None
    else:
        reading = "explicit"
        x0_arr = check_array("x0", x0, shape_last=4 * n)
        if x0_arr.ndim > 2:
            raise InvalidParameterError(
                f"x0 must have shape ({4 * n},) or (B, {4 * n}), got {x0_arr.shape}")
        if x0_arr.ndim == 2:
            sizes.append(x0_arr.shape[0])
    B = max(sizes) if sizes else None
    for k in sizes:
        if k not in (1, B):
            raise InvalidParameterError(
                f"batch sizes disagree: controllers {len(ctrls) if ctrl_batched else '-'}, "
                f"references {len(trajs) if ref_batched else '-'}, plants "
                f"{len(true) if plant_batched else '-'}, models "
                f"{len(mdl) if model_batched else '-'}, disturbances "
                f"{len(dists) if dist_batched else '-'}, x0 rows "
                f"{x0_arr.shape[0] if x0_arr is not None and x0_arr.ndim == 2 else '-'}; "
                "give sequences of equal length (or length 1)"
            )
    batch: tuple[int, ...] = () if B is None else (B,)
    if B is not None:
        if ref_batched and len(trajs) == 1 and B > 1:
            trajs = trajs * B
        if ctrl_batched and len(ctrls) == 1 and B > 1:
            ctrls = ctrls * B
        if (plant_batched or model_batched) and len(true) == 1 and B > 1 and isinstance(
                true, FlexibleJoint):
            true = FlexibleJoint(tuple(true.params) * B)
        if dist_batched and len(dists) == 1 and B > 1:
            dists = tuple(dists) * B
    stacked = stack_controllers(ctrls)
    ref_obj = _Reference(trajs, ref_batched, feedforward == "static", mdl, n)
    r0 = _reference_at_start(ref_obj, t0)               # (3, *refbatch, n)
    if x0_arr is None:
        xx = np.zeros((*batch, 4 * n))
        if reading == "on_reference":
            th0 = np.array(np.broadcast_to(r0[0], (*batch, n)))
            if feedforward == "measured":                # the command with q ≈ θ_ref(0)
                th0 = mdl.static_motor_angle(th0)
            xx[..., 2 * n:3 * n] = th0
            xx[..., 0:n] = _generic_static_link_angle(true, th0)
        elif not isinstance(true, FlexibleJoint) and hasattr(true, "static_motor_angle"):
            # at rest at 0 rad: the links at 0 held by the motors (static motor angles; an
            # equilibrium, as the single joint's x0 = 0 is, g(0) = 0 there)
            xx[..., 2 * n:3 * n] = true.static_motor_angle(np.zeros(n))
    else:
        xx = np.broadcast_to(x0_arr, (*batch, 4 * n)).astype(float).copy()
    e1_0 = np.broadcast_to(r0[0], (*batch, n)) - xx[..., 2 * n:3 * n]
    z0 = stacked.initial_state(e1_0).reshape((*batch, n * stacked.n_states))
    y0 = np.concatenate([xx, z0], axis=-1)
    return SimulationProblem(
        plant=true, model=mdl, controller=stacked, controllers=ctrls, reference=ref_obj,
        trajectories=trajs, feedforward=feedforward, disturbances=dists, t0=t0, t1=t1,
        dt=dt_eff, n_steps=n_steps, y0=y0, batch_shape=batch, options=options,
        on_failure=on_failure, initial_condition=reading,
    )
