"""The simulation driver: plant (eq. 2) + controller (+ its internal states) + reference.

One entry point, :func:`simulate`, with pluggable integration *backends*:

``"auto"`` (default)
    ``"rk4-compiled"`` (the same RK4 as ``"rk4"``, compiled by :mod:`flexjoint.simulation.batch`; equal
    to it to rounding, tested) when the problem is supported by the compiled kernels
    (polynomial references, the two NTSMC controllers, no ``gravity_compensation="measured"``),
    else ``"rk4"``. The backend actually used is ``metadata["integrator"]``.
``"rk4"``
    Fixed-step classical Runge-Kutta written in numpy (the readable reference).
    Vectorised over a batch axis. Suits both controllers; it is the right choice for the
    finite-time NTSMC, whose ``sig(e2)^{0.3}`` is not Lipschitz at ``e2 = 0``.
``"rk4-zoh"``
    Sampled (digital) controller: the law is evaluated once per step and held while RK4
    integrates the plant. Use it to see what a sampled implementation does with the
    non-Lipschitz laws (bounded chattering instead of RK4's stage-cancelling fixed points).
``"scipy"``
    :func:`scipy.integrate.solve_ivp` (``scipy_method``, default ``"DOP853"``) with
    ``rtol``/``atol``: the accuracy reference for the fixed-time NTSMC. Adaptive step
    control crawls on the finite-time law (non-Lipschitz) and on a sliding surface
    reached in finite time; use it for verification, not production.

Backend hook
------------
A backend is a function ``backend(problem: SimulationProblem) -> (t, y, info)`` returning the
saved times ``t`` (N,), the saved combined states ``y`` (N, *batch, 4 + n_states) (plant state
then controller states) and a dict of integrator statistics. Register more (e.g. compiled
kernels) with :func:`register_backend`; they must save at ``problem.save_times()`` and
reproduce ``"rk4"`` on the same grid. Everything else (u, s, errors, metadata) is
reconstructed here from the saved states, so every backend yields identical result objects.

Which integrator for which controller: the fixed-time NTSMC (Lipschitz away from ``s = 0``)
integrates well with an adaptive method (``"dopri-compiled"``, or ``"scipy"`` as the accuracy
reference); the finite-time NTSMC (``sig(e2)^{0.3}``, not Lipschitz at ``e2 = 0``) needs a
fixed step (``"auto"``/``"rk4-compiled"``/``"rk4"``; ``"rk4-zoh"`` for a sampled controller):
adaptive step control crawls on it.

Batching
--------
``x0`` of shape (B, 4), a sequence of B references, a sequence of B controllers of one type,
a sequence of B true plants (``plant=``) and/or a sequence of B disturbances run as one batch
of B simulations on a shared time grid.

Plant versus model
------------------
``params`` is the controller's model (``φ``, ``τ = −Ĵ_m u``, the gravity term of eq. 18);
``plant`` (default: ``params``) is the true plant integrated. A mismatch is a robustness
test (:mod:`flexjoint.studies.montecarlo` is built on this). Both are recorded in the metadata.
"""

from __future__ import annotations

import io
import json
import math
from collections.abc import Callable, Sequence
from contextlib import nullcontext as _nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from flexjoint._io import atomic_write_bytes, atomic_write_json, json_default
from flexjoint.control.base import Controller, stack_controllers
from flexjoint.errors import (
    InvalidParameterError,
    SimulationDivergedError,
    check_array,
    check_bounds,
    check_int,
    check_positive,
    reject_unknown,
)
from flexjoint.models.disturbance import Disturbance
from flexjoint.models.params import JointParams
from flexjoint.models.plant import link_acceleration, motor_acceleration
from flexjoint.trajectories.base import Trajectory

__all__ = [
    "simulate",
    "SimulationResult",
    "SimulationProblem",
    "register_backend",
    "available_backends",
    "INITIAL_CONDITIONS",
    "GRAVITY_COMPENSATION",
    "static_link_angle",
    "eq18_command",
    "eq18_feedforward",
]

#: readings of ``gravity_compensation`` (the motor command of eq. 18)
GRAVITY_COMPENSATION = {
    False: "theta_ref (eq. 3, §4.2): the motor tracks the plan itself",
    True: "theta_ref + (Mgl/K) sin(theta_ref) (eq. 18 feed-forward: eta replaced by the plan)",
    "measured": "theta_ref + (Mgl/K) sin(eta) (eq. 18 with the measured link angle; "
                "derivatives from the measured eta_dot and the model's eta_ddot)",
}

#: readings of the initial condition (``x0`` given as a string)
INITIAL_CONDITIONS = {
    "rest_at_zero": "plant at rest at 0 rad (x0 = 0), so e1(0) = reference(0) "
                    "(the paper's 'initial value of the trajectory' read as the initial "
                    "tracking error)",
    "on_reference": "motor at rest on the reference start (e1(0) = 0), link at its static "
                    "equilibrium for that motor angle",
}

_STATE_NAMES = ("eta", "eta_dot", "theta", "theta_dot")

_Backend = Callable[["SimulationProblem"], tuple[np.ndarray, np.ndarray, dict]]
_BACKENDS: dict[str, _Backend] = {}


def register_backend(name: str, backend: _Backend, *, overwrite: bool = False) -> None:
    """Register an integration backend under ``name`` (see the module docstring)."""
    if not isinstance(name, str) or not name:
        raise InvalidParameterError(f"backend name must be a non-empty string, got {name!r}")
    if name in _BACKENDS and not overwrite:
        raise InvalidParameterError(
            f"backend {name!r} is already registered; pass overwrite=True to replace it"
        )
    _BACKENDS[name] = backend


def available_backends() -> tuple[str, ...]:
    """Names accepted by ``simulate(method=...)``."""
    return tuple(_BACKENDS)


# ---------------------------------------------------------------------------------------------
# reference handling
# ---------------------------------------------------------------------------------------------
class _Reference:
    """Motor reference (ϑ̃, ϑ̃', ϑ̃'') for one trajectory or a batch of them."""

    def __init__(self, trajectories: tuple[Trajectory, ...], batched: bool,
                 gravity_compensation: bool, params: JointParams):
        self.trajectories = trajectories
        self.batched = batched
        self.gravity_compensation = gravity_compensation
        self.g = params.Mgl / params.K

    def __call__(self, t) -> np.ndarray:
        """Shape ``(3, *np.shape(t), *batch)``."""
        t = np.asarray(t, dtype=float)
        rs = [tr.evaluate(t, order=2) for tr in self.trajectories]
        r = np.stack(rs, axis=-1) if self.batched else rs[0]
        if self.gravity_compensation:
            r = eq18_feedforward(r, self.g)
        return r


def eq18_feedforward(ref, g: float) -> np.ndarray:
    """``ϑ̃ + g sin ϑ̃`` and its two time derivatives (``g = Mgl/K``): eq. 18 with the link
    angle replaced by the plan (``gravity_compensation=True``), for ``ref`` (3, ...)."""
    p, v, a = ref
    cs = np.cos(p)
    sn = np.sin(p)
    return np.stack([p + g * sn, v * (1.0 + g * cs), a * (1.0 + g * cs) - g * sn * v * v])


def eq18_command(x, ref, model: JointParams) -> np.ndarray:
    """Motor command of eq. 18 with the measured link angle: ``ϑ̃ + (Mgl/K) sin η``.

    Implements eq. 18 (``ϑ = ϑ̃ + (Mgl/K) sin η``) as a motor reference: with it the link of
    the nominal plant obeys eq. 17 exactly for every plan ``ϑ̃``. The derivatives use the
    measured ``η̇`` and the model's ``η̈ = (K(ϑ − η) − Mgl sin η)/J_l``.

    Parameters
    ----------
    x : ndarray (..., 4)
        Plant state (η, η̇, ϑ, ϑ̇) [rad, rad/s].
    ref : ndarray (3, ...)
        Plan ϑ̃, ϑ̃', ϑ̃'' [rad, rad/s, rad/s²] (same trailing shape as ``x[..., 0]``).
    model : JointParams
        The controller's model (K, J_l, Mgl).

    Returns
    -------
    ndarray (3, ...)
        The command and its first two time derivatives.
    """
    g = model.Mgl / model.K
    eta, etad = x[..., 0], x[..., 1]
    sn, cs = np.sin(eta), np.cos(eta)
    etadd = link_acceleration(eta, x[..., 2], model.K, model.J_l, model.Mgl)
    return np.stack([ref[0] + g * sn, ref[1] + g * cs * etad,
                     ref[2] + g * (cs * etadd - sn * etad * etad)])


def _gravity_mode(value) -> bool | str:
    """Validate ``gravity_compensation`` (False, True or "measured")."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, str) and value == "measured":
        return "measured"
    raise InvalidParameterError(
        f"gravity_compensation must be False, True (eq. 18 feed-forward with the plan) or "
        f"'measured' (eq. 18 with the measured link angle), got {value!r}"
    )


@dataclass(frozen=True, eq=False)
class SimulationProblem:
    """Everything a backend needs (validated). Times in s, angles in rad.

    Attributes
    ----------
    params : JointParams
        The controller's model.
    plants : tuple of JointParams
        The true plant(s) integrated: one (shared) or one per batch member.
    controller : Controller
        The (possibly stacked, see :func:`flexjoint.control.base.stack_controllers`)
        controller; ``controllers`` holds the per-batch originals.
    reference : callable
        ``reference(t) -> (3, *shape(t), *batch)`` motor reference ϑ̃, ϑ̃', ϑ̃''.
    disturbance : Disturbance
        ``d(t)`` [N·m] (the first of ``disturbances``).
    disturbances : tuple of Disturbance
        One (shared by the batch) or one per batch member; see :meth:`disturbance_values`.
    gravity_compensation : bool or "measured"
        See :data:`GRAVITY_COMPENSATION`; with ``"measured"`` the motor command depends on
        the state (:meth:`command`).
    on_failure : {"raise", "flag"}
        What a backend does when a batch member diverges: raise, or flag it (its saved
        states are NaN from the failure on; ``info["failed_step"]``) and go on.
    t0, t1, dt : float
        Time span and the fixed step (``dt = (t1 - t0)/n_steps`` exactly).
    n_steps, save_every : int
    y0 : ndarray, shape (*batch, 4 + n_states)
        Initial plant state then controller states.
    """

    params: JointParams
    controller: Controller
    controllers: tuple[Controller, ...]
    reference: Callable[[Any], np.ndarray]
    trajectories: tuple[Trajectory, ...]
    disturbance: Disturbance
    gravity_compensation: bool
    t0: float
    t1: float
    dt: float
    n_steps: int
    save_every: int
    y0: np.ndarray
    batch_shape: tuple[int, ...]
    rtol: float
    atol: float
    max_abs_state: float
    options: dict[str, Any] = field(default_factory=dict)
    plants: tuple[JointParams, ...] = ()
    disturbances: tuple[Disturbance, ...] = ()
    on_failure: str = "raise"

    def __post_init__(self) -> None:
        if not self.plants:
            object.__setattr__(self, "plants", (self.params,))
        if not self.disturbances:
            object.__setattr__(self, "disturbances", (self.disturbance,))
        pl = self.plants
        arrs = tuple(getattr(pl[0], n) if len(pl) == 1 else np.array([getattr(q, n) for q in pl])
                     for n in ("K", "J_m", "J_l", "Mgl"))
        object.__setattr__(self, "_plant_arrays", arrs)

    @property
    def n_states(self) -> int:
        return self.controller.n_states

    @property
    def plant_arrays(self) -> tuple:
        """True-plant ``(K, J_m, J_l, Mgl)``: floats, or (B,) arrays for per-run plants."""
        return self._plant_arrays  # type: ignore[attr-defined]

    @property
    def disturbance_is_zero(self) -> bool:
        return all(d.is_zero for d in self.disturbances)

    def disturbance_values(self, t) -> np.ndarray:
        """``d(t)`` [N·m]: shape ``t.shape`` (shared) or ``(*t.shape, B)`` (per run)."""
        if len(self.disturbances) == 1:
            return np.asarray(self.disturbances[0](t), dtype=float)
        return np.stack([np.asarray(d(t), dtype=float) for d in self.disturbances], axis=-1)

    def command(self, x, ref) -> np.ndarray:
        """Motor reference the controller tracks, from the plan reference ``ref`` (3, ...)."""
        if self.gravity_compensation == "measured":
            return eq18_command(x, ref, self.params)
        return ref

    def plant_rhs(self, x, tau, d) -> np.ndarray:
        """``dx/dt`` of the true plant (eq. 2) for state ``x`` (..., 4) and torque ``tau``."""
        K, J_m, J_l, Mgl = self.plant_arrays
        eta = x[..., 0]
        th = x[..., 2]
        out = np.empty(np.broadcast_shapes(x.shape, np.shape(tau) + (4,)))
        out[..., 0] = x[..., 1]
        out[..., 1] = link_acceleration(eta, th, K, J_l, Mgl)
        out[..., 2] = x[..., 3]
        out[..., 3] = motor_acceleration(eta, th, tau, d, K, J_m)
        return out

    def save_indices(self) -> np.ndarray:
        """Step indices saved: 0, save_every, ..., and always the last step."""
        idx = np.arange(0, self.n_steps + 1, self.save_every)
        if idx[-1] != self.n_steps:
            idx = np.append(idx, self.n_steps)
        return idx

    def save_times(self) -> np.ndarray:
        return self.t0 + self.save_indices() * self.dt

    def rhs(self, t, y, ref, d) -> np.ndarray:
        """``dy/dt`` for combined state ``y`` (*batch, 4 + n), reference ``ref`` (3, *batch)."""
        p = self.params
        x = y[..., :4]
        z = y[..., 4:]
        u, _s, zd = self.controller._evaluate_impl(t, x, self.command(x, ref), z, p)
        tau = -p.J_m * u
        out = np.empty(y.shape)
        out[..., :4] = self.plant_rhs(x, tau, d)
        if self.n_states:
            out[..., 4:] = zd
        return out

    def diverged(self, t: float, y: np.ndarray) -> SimulationDivergedError:
        """Build the error for the first offending entry of ``y`` at time ``t``."""
        bad = ~(np.abs(y) <= self.max_abs_state)
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        comp = idx[-1]
        name = _STATE_NAMES[comp] if comp < 4 else f"controller state z[{comp - 4}]"
        where = f" (batch element {idx[:-1]})" if idx[:-1] else ""
        val = y[idx]
        kind = "non-finite" if not np.isfinite(val) else f"|{name}| > max_abs_state"
        return SimulationDivergedError(
            f"simulation diverged at t={t:.6g} s: {kind} {name}={val!r}{where}; "
            f"reduce dt (now {self.dt:g} s), use method='scipy' to cross-check, or choose "
            "gentler gains",
            time=float(t), quantity=name,
        )


class _FailureGuard:
    """Divergence handling of the fixed-step numpy backends (``problem.on_failure``).

    ``"raise"``: the first state beyond ``max_abs_state`` (or not finite) raises. ``"flag"``:
    that batch member is marked failed at this step, its state is reset to 0 so that it
    cannot poison the others (vectorised arithmetic), and its saved states are set to NaN
    from the failure on by :meth:`finish`.
    """

    def __init__(self, problem: SimulationProblem):
        self.problem = problem
        self.flag = problem.on_failure == "flag"
        self.failed_step = np.full(problem.batch_shape, problem.n_steps + 1, dtype=np.int64)

    def check(self, step: int, t: float, y: np.ndarray) -> None:
        lim = self.problem.max_abs_state
        if np.abs(y).max() <= lim:
            return
        if not self.flag:
            raise self.problem.diverged(t, y)
        bad = ~np.all(np.abs(y) <= lim, axis=-1)
        new = bad & (self.failed_step > self.problem.n_steps)
        self.failed_step = np.where(new, step, self.failed_step)
        y[bad] = 0.0

    def finish(self, out: np.ndarray, info: dict) -> dict:
        if self.flag:
            keep = self.problem.save_indices()
            late = keep.reshape((-1,) + (1,) * self.failed_step.ndim) >= self.failed_step
            out[late] = np.nan
            info["failed_step"] = self.failed_step
        return info


def _fixed_step_setup(problem: SimulationProblem, times: np.ndarray):
    """Reference ``R`` (3, len(times), *batch) and ``d`` (None if zero) on ``times``, the saved
    step indices, the output buffer (first row = y0), the state and the failure guard."""
    R = problem.reference(times)
    D = None if problem.disturbance_is_zero else problem.disturbance_values(times)
    keep = problem.save_indices()
    out = np.empty((keep.size, *problem.y0.shape))
    y = problem.y0.copy()
    out[0] = y
    return R, D, keep, out, y, _FailureGuard(problem)


def _rk4_backend(problem: SimulationProblem):
    """Classical RK4 on the fixed grid; the reference and d are precomputed at half steps."""
    n, dt = problem.n_steps, problem.dt
    half = problem.t0 + 0.5 * dt * np.arange(2 * n + 1)
    R, D, keep, out, y, guard = _fixed_step_setup(problem, half)   # R: (3, 2n+1, *batch)
    j = 1
    rhs = problem.rhs
    t0 = problem.t0
    with np.errstate(all="ignore") if guard.flag else _nullcontext():
        for k in range(n):
            t = t0 + k * dt
            i = 2 * k
            if D is None:
                d0 = d1 = d2 = 0.0
            else:
                d0, d1, d2 = D[i], D[i + 1], D[i + 2]
            r1 = R[:, i + 1]
            k1 = rhs(t, y, R[:, i], d0)
            k2 = rhs(t + 0.5 * dt, y + (0.5 * dt) * k1, r1, d1)
            k3 = rhs(t + 0.5 * dt, y + (0.5 * dt) * k2, r1, d1)
            k4 = rhs(t + dt, y + dt * k3, R[:, i + 2], d2)
            y = y + (dt / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
            guard.check(k + 1, t + dt, y)
            if j < keep.size and keep[j] == k + 1:
                out[j] = y
                j += 1
    return problem.save_times(), out, guard.finish(out, {"n_steps": n,
                                                         "n_rhs_evaluations": 4 * n})


def _rk4_zoh_backend(problem: SimulationProblem):
    """Digital controller: the law is evaluated once per step at ``t_k`` and held (zero-order
    hold) while RK4 integrates the plant; controller states advance by ``dt · ż(t_k)``.

    Models a sampled implementation (sampling period ``dt``). Unlike ``"rk4"``, it has no
    spurious fixed points of the RK4 map for the non-Lipschitz laws (a state with e ≠ 0 that
    the four stage evaluations cancel out); instead the discrete loop chatters, as a real
    sampled sliding-mode controller does. First order in ``dt`` for the tracking error.
    """
    n, dt = problem.n_steps, problem.dt
    t_grid = problem.t0 + dt * np.arange(n + 1)
    R, D, keep, out, y, guard = _fixed_step_setup(problem, t_grid)  # R: (3, n+1, *batch)
    j = 1
    p = problem.params
    ctrl = problem.controller
    plant = problem.plant_rhs

    with np.errstate(all="ignore") if guard.flag else _nullcontext():
        for k in range(n):
            t = problem.t0 + k * dt
            x = y[..., :4]
            u, _s, zd = ctrl._evaluate_impl(t, x, problem.command(x, R[:, k]), y[..., 4:], p)
            tau = -p.J_m * u
            d = 0.0 if D is None else D[k]    # disturbance sampled like the control (held)
            k1 = plant(x, tau, d)
            k2 = plant(x + 0.5 * dt * k1, tau, d)
            k3 = plant(x + 0.5 * dt * k2, tau, d)
            k4 = plant(x + dt * k3, tau, d)
            y = np.concatenate([x + (dt / 6.0) * (k1 + 2.0 * (k2 + k3) + k4),
                                y[..., 4:] + dt * np.broadcast_to(zd, y[..., 4:].shape)],
                               axis=-1)
            guard.check(k + 1, t + dt, y)
            if j < keep.size and keep[j] == k + 1:
                out[j] = y
                j += 1
    return problem.save_times(), out, guard.finish(
        out, {"n_steps": n, "control": "zero-order hold, period dt"})


def _scipy_backend(problem: SimulationProblem):
    """Adaptive :func:`scipy.integrate.solve_ivp` over the flattened batch."""
    from scipy.integrate import solve_ivp

    shape = problem.y0.shape
    method = problem.options.get("scipy_method", "DOP853")
    t_eval = problem.save_times()
    lim = problem.max_abs_state
    if problem.on_failure != "raise":
        raise InvalidParameterError(
            "on_failure='flag' needs a fixed-step backend (one failed run would stop the "
            "adaptive solver of the whole batch); use method='rk4' or 'rk4-compiled'"
        )
    zero = problem.disturbance_is_zero

    def fun(t, yflat):
        y = yflat.reshape(shape)
        if not np.abs(y).max() <= lim:
            raise problem.diverged(t, y)
        d = 0.0 if zero else problem.disturbance_values(t)
        return problem.rhs(t, y, problem.reference(t), d).ravel()

    sol = solve_ivp(fun, (problem.t0, problem.t1), problem.y0.ravel(), method=method,
                    t_eval=t_eval, rtol=problem.rtol, atol=problem.atol)
    if not sol.success:
        raise SimulationDivergedError(
            f"scipy solve_ivp ({method}) failed at t={sol.t[-1] if sol.t.size else problem.t0:g}"
            f" s: {sol.message}; use method='rk4' or loosen rtol/atol",
            time=float(sol.t[-1]) if sol.t.size else problem.t0, quantity="integrator",
        )
    y = sol.y.T.reshape((t_eval.size, *shape))
    return t_eval, y, {"scipy_method": method, "nfev": int(sol.nfev),
                       "n_output_points": int(sol.t.size)}


register_backend("rk4", _rk4_backend)
register_backend("rk4-zoh", _rk4_zoh_backend)
register_backend("scipy", _scipy_backend)


# ---------------------------------------------------------------------------------------------
# result
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Time histories of one (batched) closed-loop simulation.

    Arrays have the time axis first and then the batch shape (``()`` for a single run).

    Attributes
    ----------
    t : ndarray (N,)
        Times [s].
    x : ndarray ``(N, *batch, 4)``
        Plant state (η, η̇, ϑ, ϑ̇) [rad, rad/s].
    z : ndarray ``(N, *batch, n_states)``
        Controller internal states.
    u : ndarray ``(N, *batch)``
        Control input u = -τ_m/J_m [rad/s²].
    tau : ndarray ``(N, *batch)``
        Motor torque τ_m [N·m].
    s : ndarray ``(N, *batch)``
        Sliding variable [rad/s].
    e1, e2 : ndarray ``(N, *batch)``
        Motor tracking error ϑ̃ - ϑ [rad] (eq. 3) and its rate [rad/s].
    E : ndarray ``(N, *batch)``
        Residual vibration η - ϑ [rad] (eq. 4).
    reference : ndarray ``(3, N, *batch)``
        Tracked motor reference ϑ̃, ϑ̃', ϑ̃'' [rad, rad/s, rad/s²].
    disturbance : ndarray (N,) or (N, B)
        d(t) [N·m] (one column per run for per-run disturbances).
    metadata : dict
        Parameters, gains, integrator, dt, tolerances, initial-condition reading, ...
    """

    t: np.ndarray
    x: np.ndarray
    z: np.ndarray
    u: np.ndarray
    tau: np.ndarray
    s: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    E: np.ndarray
    reference: np.ndarray
    disturbance: np.ndarray
    metadata: dict[str, Any]

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return self.u.shape[1:]

    @property
    def motor_angle(self) -> np.ndarray:
        """ϑ(t) [rad], shape ``(N, *batch)``."""
        return self.x[..., 2]

    @property
    def link_angle(self) -> np.ndarray:
        """η(t) [rad], shape ``(N, *batch)``."""
        return self.x[..., 0]

    @property
    def failed(self) -> np.ndarray:
        """Batch members that diverged (``on_failure="flag"``; their arrays are NaN from the
        failure on), shape ``batch_shape``."""
        return np.asarray(self.metadata.get("failed", False), dtype=bool).reshape(
            self.batch_shape)

    _ARRAYS = ("t", "x", "z", "u", "tau", "s", "e1", "e2", "E", "reference", "disturbance")

    def __getitem__(self, index: int) -> SimulationResult:
        """One member of a batched result (``result[i]``)."""
        if not self.batch_shape:
            raise InvalidParameterError("result is not batched; index only batched results")
        b = self.batch_shape[0]
        if not isinstance(index, (int, np.integer)) or not -b <= index < b:
            raise InvalidParameterError(f"batch index must be an int in [-{b}, {b}), got {index!r}")
        md = dict(self.metadata)
        ctrl = md.get("controller")
        if isinstance(ctrl, list):
            md["controller"] = ctrl[index]
        for key in ("reference", "plant", "disturbance"):
            if isinstance(md.get(key), list):
                md[key] = md[key][index]
        if isinstance(md.get("failed"), list):
            md["failed"] = md["failed"][index]
        md["batch_index"] = int(index)
        return SimulationResult(
            t=self.t, x=self.x[:, index], z=self.z[:, index], u=self.u[:, index],
            tau=self.tau[:, index], s=self.s[:, index], e1=self.e1[:, index],
            e2=self.e2[:, index], E=self.E[:, index], reference=self.reference[:, :, index],
            disturbance=(self.disturbance[:, index] if self.disturbance.ndim > 1
                         else self.disturbance), metadata=md,
        )

    def to_dict(self, *, arrays: bool = True) -> dict[str, Any]:
        """JSON-friendly dict (``arrays=False`` keeps only the metadata)."""
        d: dict[str, Any] = {"metadata": self.metadata}
        if arrays:
            d.update({
                "t_s": self.t.tolist(), "x": self.x.tolist(), "z": self.z.tolist(),
                "u_rad_per_s2": self.u.tolist(), "tau_Nm": self.tau.tolist(),
                "s_rad_per_s": self.s.tolist(), "e1_rad": self.e1.tolist(),
                "e2_rad_per_s": self.e2.tolist(), "E_rad": self.E.tolist(),
                "reference": self.reference.tolist(), "disturbance_Nm": self.disturbance.tolist(),
            })
        return d

    def save(self, path) -> Path:
        """Write ``.npz`` (arrays + metadata JSON) or ``.json`` (:meth:`to_dict`), atomically."""
        path = Path(path)
        if path.suffix == ".json":
            return atomic_write_json(path, self.to_dict())
        if path.suffix == ".npz":
            buf = io.BytesIO()
            np.savez_compressed(buf, **{k: getattr(self, k) for k in self._ARRAYS},
                                metadata=np.array(json.dumps(self.metadata, default=json_default)))
            return atomic_write_bytes(path, buf.getvalue())
        raise InvalidParameterError(
            f"path must end in .npz or .json, got {str(path)!r}; choose one of these formats"
        )

    @classmethod
    def load(cls, path) -> SimulationResult:
        """Read a result written by :meth:`save` (``.npz`` only)."""
        with np.load(Path(path), allow_pickle=False) as f:
            data = {k: f[k] for k in cls._ARRAYS}
            md = json.loads(str(f["metadata"]))
        return cls(**data, metadata=md)


# ---------------------------------------------------------------------------------------------
# driver
# ---------------------------------------------------------------------------------------------
_OPTIONS = ("scipy_method",)


def static_link_angle(theta, params: JointParams | Sequence[JointParams]):
    """Link angle at rest for motor angle ϑ: η with ``K(ϑ − η) = Mgl sin η`` (Newton).

    Parameters
    ----------
    theta : array_like
        Motor angle(s) [rad].
    params : JointParams or sequence of JointParams
        One plant, or one per element of ``theta`` (last axis).

    Returns
    -------
    ndarray
        η [rad], the shape of ``theta`` broadcast with the plants.
    """
    if isinstance(params, JointParams):
        g = params.Mgl / params.K
    else:
        g = np.array([q.Mgl / q.K for q in params])
    theta = np.asarray(theta, dtype=float)
    eta = np.array(np.broadcast_to(theta, np.broadcast_shapes(theta.shape, np.shape(g))))
    for _ in range(50):
        f = eta + g * np.sin(eta) - theta
        eta = eta - f / (1.0 + g * np.cos(eta))
    return eta


def _auto_method(problem: SimulationProblem) -> str:
    """``"rk4-compiled"`` when the compiled kernels support ``problem``, else ``"rk4"``."""
    try:
        from flexjoint.simulation.batch import compiled_supports
    except ImportError:                     # numba missing: the numpy reference
        return "rk4"
    return "rk4-compiled" if compiled_supports(problem) else "rk4"


def _as_batch(name: str, value, cls, hint: str) -> tuple[tuple, bool]:
    """``(items, batched)`` for one object or a non-empty sequence of them (also the
    validator of :func:`flexjoint.simulation.batch.simulate_batch`)."""
    if isinstance(value, cls):
        return (value,), False
    if isinstance(value, Sequence) and not isinstance(value, str) and len(value) > 0 and all(
            isinstance(v, cls) for v in value):
        return tuple(value), True
    raise InvalidParameterError(
        f"{name} must be a {cls.__name__} or a non-empty sequence of them, got "
        f"{type(value).__name__}; {hint}"
    )


def simulate(params: JointParams, controller, reference, *, t_span=(0.0, 5.0), x0=None,
             dt: float = 1e-4, method: str = "auto", disturbance=None, plant=None,
             gravity_compensation: bool | str = False, rtol: float = 1e-10,
             atol: float = 1e-12, save_every: int = 1, max_abs_state: float = 1e6,
             on_failure: str = "raise", **options) -> SimulationResult:
    """Simulate the closed loop plant (eq. 2) + controller tracking a motor reference.

    Parameters
    ----------
    params : JointParams
        The controller's model (φ, ``τ = −Ĵ_m u``, eq. 18 gravity term); also the plant
        unless ``plant`` is given.
    controller : Controller or sequence of Controller
        A sequence (one type) makes a batch.
    reference : Trajectory or sequence of Trajectory
        Motor reference ϑ̃(t) (eq. 58 for the paper). A sequence makes a batch.
    t_span : (float, float)
        Start and end time [s].
    x0 : None, str or array_like (4,) or (B, 4)
        Initial plant state. ``None`` or ``"rest_at_zero"``: at rest at 0 rad (the paper's
        §4.2 reading: e1(0) = ϑ̃(0)); ``"on_reference"``: motor at rest on ϑ̃(0) (e1(0) = 0).
        Controller states start at ``controller.initial_state`` (zeros).
    dt : float
        Fixed step [s] of ``"rk4"`` (adjusted down so that it divides the span; the value
        used is in ``metadata["dt_s"]``); also the output spacing of ``"scipy"``.
    method : str
        Backend name: ``"auto"`` (default: ``"rk4-compiled"`` when supported, else
        ``"rk4"``; both the same fixed-step RK4), ``"rk4"``, ``"rk4-zoh"``, ``"scipy"``, or a
        registered one (``"rk4-compiled"``, ``"rk4-zoh-compiled"``, ``"dopri-compiled"``,
        ``"dop853-compiled"`` from :mod:`flexjoint.simulation.batch`). Fixed-time NTSMC: an adaptive
        method (``"dopri-compiled"``; ``"scipy"`` as the reference) is accurate and fast.
        Finite-time NTSMC (non-Lipschitz ``sig(e2)^{0.3}``): use a fixed step (``"auto"``).
        The backend used is ``metadata["integrator"]``.
    disturbance : Disturbance or sequence of Disturbance, optional
        Motor-side disturbance torque d(t) [N·m] (unknown to the controller); a sequence
        gives one per batch member.
    plant : JointParams or sequence of JointParams, optional
        The true plant (default: ``params``); a sequence gives one per batch member. The
        controller keeps ``params`` as its model (robustness / model-mismatch studies).
    gravity_compensation : False, True or "measured"
        What the motor tracks (:data:`GRAVITY_COMPENSATION`): the plan ϑ̃ (False, the
        paper's §4.2), ϑ̃ + (Mgl/K) sin ϑ̃ (True: eq. 18 with the link replaced by the plan,
        a feed-forward), or ϑ̃ + (Mgl/K) sin η with the measured η ("measured": eq. 18
        itself, eq. 17 exact in the nominal plant; numpy backends only). Mgl/K of the model.
    rtol, atol : float
        Tolerances of the adaptive backend.
    save_every : int
        Keep every ``save_every``-th step (the last one is always kept).
    max_abs_state : float
        Abort with :class:`~flexjoint.errors.SimulationDivergedError` once any state
        exceeds this magnitude (or is not finite).
    on_failure : {"raise", "flag"}
        ``"flag"`` (fixed-step backends): a diverging batch member does not abort the batch;
        its arrays are NaN from the failure on and ``result.failed`` marks it.
    **options
        ``scipy_method`` (default "DOP853"). Unknown options are rejected by name.

    Returns
    -------
    SimulationResult
    """
    if options:
        known = (*_OPTIONS, "t_span", "x0", "dt", "method", "disturbance", "plant",
                 "gravity_compensation", "rtol", "atol", "save_every", "max_abs_state",
                 "on_failure")
        bad = {k: v for k, v in options.items() if k not in _OPTIONS}
        reject_unknown(bad, known, context="simulate() options")
    if not isinstance(params, JointParams):
        raise InvalidParameterError(
            f"params must be a JointParams, got {type(params).__name__}; use JointParams.paper()"
        )
    # controllers
    if isinstance(controller, Controller):
        ctrls: tuple[Controller, ...] = (controller,)
        ctrl_batched = False
    elif isinstance(controller, Sequence) and all(isinstance(c, Controller) for c in controller):
        ctrls = tuple(controller)
        ctrl_batched = True
    else:
        raise InvalidParameterError(
            f"controller must be a Controller or a sequence of them, got "
            f"{type(controller).__name__}; use FixedTimeNTSMC() or FiniteTimeNTSMC()"
        )
    stacked = stack_controllers(ctrls)
    # references
    if isinstance(reference, Trajectory):
        trajs: tuple[Trajectory, ...] = (reference,)
        ref_batched = False
    elif isinstance(reference, Sequence) and reference and all(
            isinstance(r, Trajectory) for r in reference):
        trajs = tuple(reference)
        ref_batched = True
    else:
        raise InvalidParameterError(
            f"reference must be a Trajectory or a sequence of them, got "
            f"{type(reference).__name__}; use e.g. HOTP(4.2146e-3, 2.928, start, end)"
        )
    t0, t1 = check_bounds("t_span", t_span, unit="s")
    dt = check_positive("dt", dt, unit="s")
    if dt > t1 - t0:
        raise InvalidParameterError(
            f"dt must be <= the span t_span[1] - t_span[0] = {t1 - t0!r} s, got {dt!r} s"
        )
    n_steps = int(math.ceil((t1 - t0) / dt - 1e-9))
    dt_eff = (t1 - t0) / n_steps
    save_every = check_int("save_every", save_every, minimum=1)
    rtol = check_positive("rtol", rtol)
    atol = check_positive("atol", atol)
    max_abs_state = check_positive("max_abs_state", max_abs_state)
    if not isinstance(method, str) or (method != "auto" and method not in _BACKENDS):
        raise InvalidParameterError(
            f"method must be one of 'auto', {', '.join(map(repr, _BACKENDS))}, got "
            f"{method!r}"
        )
    if disturbance is None:
        dists: tuple[Disturbance, ...] = (Disturbance.none(),)
        dist_batched = False
    else:
        dists, dist_batched = _as_batch("disturbance", disturbance, Disturbance,
                                        "use e.g. Disturbance.step(1.0) or None")
    if plant is None:
        plants: tuple[JointParams, ...] = (params,)
        plant_batched = False
    else:
        plants, plant_batched = _as_batch("plant", plant, JointParams,
                                          "use e.g. JointParams.paper().replace(K=...)")
    gravity_compensation = _gravity_mode(gravity_compensation)
    if on_failure not in ("raise", "flag"):
        raise InvalidParameterError(f"on_failure must be 'raise' or 'flag', got {on_failure!r}")
    scipy_method = options.get("scipy_method", "DOP853")
    if not isinstance(scipy_method, str):
        raise InvalidParameterError(f"scipy_method must be a string, got {scipy_method!r}")

    ref_obj = _Reference(trajs, ref_batched, gravity_compensation is True, params)
    # batch shape
    sizes = []
    if ctrl_batched:
        sizes.append(len(ctrls))
    if ref_batched:
        sizes.append(len(trajs))
    if plant_batched:
        sizes.append(len(plants))
    if dist_batched:
        sizes.append(len(dists))
    if isinstance(x0, str) or x0 is None:
        reading = "rest_at_zero" if x0 is None else x0
        if reading not in INITIAL_CONDITIONS:
            raise InvalidParameterError(
                f"x0 must be an array (4,) or (B, 4), None or one of "
                f"{', '.join(map(repr, INITIAL_CONDITIONS))}, got {x0!r}"
            )
        x0_arr = None
    else:
        reading = "explicit"
        x0_arr = check_array("x0", x0, shape_last=4)
        if x0_arr.ndim > 2:
            raise InvalidParameterError(f"x0 must have shape (4,) or (B, 4), got {x0_arr.shape}")
        if x0_arr.ndim == 2:
            sizes.append(x0_arr.shape[0])
    B = max(sizes) if sizes else None
    for n in sizes:
        if n not in (1, B):
            raise InvalidParameterError(
                f"batch sizes disagree: controllers {len(ctrls) if ctrl_batched else '-'}, "
                f"references {len(trajs) if ref_batched else '-'}, plants "
                f"{len(plants) if plant_batched else '-'}, disturbances "
                f"{len(dists) if dist_batched else '-'}, x0 rows "
                f"{x0_arr.shape[0] if x0_arr is not None and x0_arr.ndim == 2 else '-'}; "
                "give sequences of equal length (or length 1)"
            )
    batch: tuple[int, ...] = () if B is None else (B,)
    if B is not None:
        if ref_batched and len(trajs) == 1 and B > 1:
            trajs = trajs * B
            ref_obj = _Reference(trajs, True, gravity_compensation is True, params)
        if ctrl_batched and len(ctrls) == 1 and B > 1:
            ctrls = ctrls * B
            stacked = stack_controllers(ctrls)
        if plant_batched and len(plants) == 1 and B > 1:
            plants = plants * B
        if dist_batched and len(dists) == 1 and B > 1:
            dists = dists * B
    r0 = ref_obj(np.float64(t0))                        # (3, *refbatch)
    if x0_arr is None:
        xx = np.zeros((*batch, 4))
        if reading == "on_reference":
            th0 = np.broadcast_to(r0[0], batch)
            if gravity_compensation == "measured":      # the command with η ≈ ϑ̃(0)
                th0 = th0 + params.Mgl / params.K * np.sin(th0)
            xx[..., 2] = th0
            xx[..., 0] = static_link_angle(th0, plants if plant_batched else plants[0])
    else:
        xx = np.broadcast_to(x0_arr, (*batch, 4)).astype(float).copy()
    z0 = stacked.initial_state(xx, r0)
    y0 = np.concatenate([xx, np.broadcast_to(z0, (*batch, stacked.n_states))], axis=-1)

    problem = SimulationProblem(
        params=params, controller=stacked, controllers=ctrls, reference=ref_obj,
        trajectories=trajs, disturbance=dists[0], gravity_compensation=gravity_compensation,
        t0=t0, t1=t1, dt=dt_eff, n_steps=n_steps, save_every=save_every, y0=y0,
        batch_shape=batch, rtol=rtol, atol=atol, max_abs_state=max_abs_state,
        options={"scipy_method": scipy_method}, plants=plants, disturbances=dists,
        on_failure=on_failure,
    )
    used = _auto_method(problem) if method == "auto" else method
    t, y, info = _BACKENDS[used](problem)
    return _build_result(problem, used, t, y, info, reading, requested=method)


def _build_result(problem: SimulationProblem, method, t, y, info, reading, *,
                  requested: str | None = None) -> SimulationResult:
    p = problem.params
    info = dict(info)
    failed_step = info.pop("failed_step", None)
    failed = (np.zeros(problem.batch_shape, dtype=bool) if failed_step is None
              else np.asarray(failed_step) <= problem.n_steps)
    x = y[..., :4]
    z = y[..., 4:]
    ref = problem.reference(t)                          # (3, N) or (3, N, *batch)
    ref = ref.reshape(ref.shape + (1,) * (2 + len(problem.batch_shape) - ref.ndim))
    ref = np.broadcast_to(ref, (3, t.size, *problem.batch_shape))
    with np.errstate(all="ignore") if np.any(failed) else _nullcontext():
        ref = np.broadcast_to(problem.command(x, ref), ref.shape)
        u, s, _ = problem.controller._evaluate_impl(t, x, ref, z, p)
    u = np.broadcast_to(u, (t.size, *problem.batch_shape)).copy()
    s = np.broadcast_to(s, (t.size, *problem.batch_shape)).copy()
    ok = np.isfinite(u) & np.isfinite(s) | failed
    if not np.all(ok):
        k = int(np.argwhere(~ok)[0][0])
        raise SimulationDivergedError(
            f"control input or sliding variable not finite at t={t[k]:.6g} s; reduce dt or "
            "choose other gains", time=float(t[k]), quantity="u")
    e1 = ref[0] - x[..., 2]
    e2 = ref[1] - x[..., 3]
    d = problem.disturbance_values(t)
    ctrl_md = [c.to_dict() for c in problem.controllers]
    plant_md = [q.to_dict() for q in problem.plants]
    dist_md = [q.to_dict() for q in problem.disturbances]
    ref_md = [_describe_trajectory(tr) for tr in problem.trajectories]
    batched_c = len(ctrl_md) > 1
    md = {
        "params": p.to_dict(),
        "controller_params": p.to_dict(),
        "plant": plant_md if len(plant_md) > 1 else plant_md[0],
        "plant_is_model": all(q == p for q in problem.plants),
        "controller": ctrl_md if batched_c else ctrl_md[0],
        "reference": ref_md if len(ref_md) > 1 else ref_md[0],
        "gravity_compensation": problem.gravity_compensation,
        "tracked_reference": GRAVITY_COMPENSATION[problem.gravity_compensation],
        "initial_condition": reading,
        "initial_condition_reading": INITIAL_CONDITIONS.get(reading, "explicit x0 given"),
        "x0": problem.y0[..., :4].tolist(),
        "integrator": method,
        "method_requested": method if requested is None else requested,
        "dt_s": problem.dt,
        "n_steps": problem.n_steps,
        "save_every": problem.save_every,
        "t_span_s": [problem.t0, problem.t1],
        "rtol": problem.rtol,
        "atol": problem.atol,
        "max_abs_state": problem.max_abs_state,
        "disturbance": dist_md if len(dist_md) > 1 else dist_md[0],
        "batch_shape": list(problem.batch_shape),
        "integrator_stats": info,
        "on_failure": problem.on_failure,
        "failed": failed.tolist(),
    }
    if method == "scipy":
        md["scipy_method"] = problem.options["scipy_method"]
    return SimulationResult(t=np.asarray(t, float), x=x.copy(), z=z.copy(), u=u,
                            tau=-p.J_m * u, s=s, e1=e1, e2=e2, E=x[..., 0] - x[..., 2],
                            reference=np.array(ref), disturbance=np.asarray(d, float),
                            metadata=md)


def _describe_trajectory(tr: Trajectory) -> dict[str, Any]:
    d: dict[str, Any] = {"type": type(tr).__name__, "repr": repr(tr), "t_f_s": tr.t_f,
                         "start_rad": tr.start, "end_rad": tr.end}
    if hasattr(tr, "eps6"):
        d["eps6"] = float(tr.eps6)
    return d
