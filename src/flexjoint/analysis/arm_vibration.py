"""Modes and residual vibration of elastic-joint arms along a plan (issue 12, items 1-2).

Modes
-----
:func:`modes_along_path` -- the held-motor link modes (:func:`~flexjoint.analysis.modes.
held_motor_modes`: ``(K + ∂g/∂q) φ = ω² M(q) φ``) at the poses ``q_d(t)`` of a link plan.

:func:`closed_loop_modes` -- the closed loop (plant + one law per joint + its internal states)
linearised about the rest equilibrium at ``q`` by a central-difference Jacobian of the
closed-loop right-hand side; eigenvalues ``λ`` give frequencies ``|Im λ|/2π`` and damping
ratios ``−Re λ/|λ|``. Laws with fractional powers of the errors (the fixed-time NTSMC's
``|s|^{1−α_s}`` reaching term, the finite-time NTSMC's ``sig(e)^α`` surface) have no
linearisation at zero error (their slope grows like ``h^{α−1}`` as the step ``h`` shrinks):
the result then says so (``linearizable=False`` and a message) instead of returning numbers
(with exact motor tracking the links then see the *held-motor* modes).

Residual vibration of an arm plan
---------------------------------
Definition (:func:`simulated_residual`): simulate the nonlinear closed loop through
:func:`flexjoint.simulate` (compiled arm backends when they support the case) from rest,
then over the window ``[duration_s, duration_s + settle]`` take, per joint, the amplitude of
``q_i − goal_i``, i.e. half its peak-to-peak (a static offset, e.g. of a perturbed plant
tracking the nominal static reference, is reported apart as ``offset_rad``); the residual is
the largest over the joints.

Modal estimate (:func:`modal_residual`): the motors follow the motor reference ``θ_d(t)``
exactly (the motion model of :mod:`flexjoint.optimize.arm_problem`), the link equation is
linearised about the goal pose ``q_f``: ``M δq̈ + (K + G) δq = K δθ_d`` with
``δq = q − q_f``, ``G = ∂g/∂q(q_f)``. In held-motor modal coordinates ``δq = Φ η``
(``Φᵀ M Φ = I``) each mode is ``η̈_k + ω_k² η_k = φ_kᵀ K δθ_d`` and, exactly as for the
single joint (:mod:`flexjoint.analysis.vibration`, Duhamel), after the motion ends

    η_k(t) = −Re(e^{iω_k t} C_k),    C_k = ω_k⁻² φ_kᵀ K ∫₀^T θ̇_d(s) e^{−iω_k s} ds,

so ``δq_i(t) = Σ_k Φ_ik η_k(t)``; the estimate is half the peak-to-peak of that signal over
the same window as the simulation (``method="window"``) or the bound
``Σ_k |Φ_ik| |C_k|`` (``method="bound"``, what optimisers minimise). The motor-rate
transforms are closed form for per-joint polynomial / step / shaped trajectories
(:func:`~flexjoint.analysis.vibration.residual_transform_of`); for the static reference
``θ_d = q_d + K⁻¹ g(q_d)`` (eq. 18) and the exact (flatness) reference they use the same
linearisation at the goal (``(I + K⁻¹G) F_q`` and ``(I + K⁻¹G + iωK⁻¹D_l − ω²K⁻¹M) F_q``:
for the latter the modal estimate is zero, as the exact reference is); any other reference is
integrated numerically (Gauss-Legendre panels). For one joint the estimate is the closed form
``|Δ| |F(ω t_f)|`` of :func:`~flexjoint.analysis.vibration.residual_vibration`.
Damping (``D``, ``D_l``) is ignored by the estimate (conservative; the built-in arms have
none).

In a motor PD loop (``modal_residual(..., loop="pd-feedforward")``) the motors do not follow
``θ_d`` exactly: the PD spring in series with the joint lowers the link modes (~5 % on
planar2) and the ideal-motor estimate is then off by ~90 %. The loop estimate follows the
linearised arm *and* motors, ``y = (q − q_d, θ − θ_d)``, through their ``4n`` complex modes
along the plan (damping included, matched node to node with a parallel-transport gauge),
forced by ``−f`` on the links and the feed-forward's stiffness error ``(K̂ − K)(θ_d − q_d)``
on the motors; within 1.1 % of the closed-loop simulation up to 30° per joint on planar2
(docs/arm-modes.md).

Angles in radians, times in seconds, frequencies in Hz (``ω`` in rad/s).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flexjoint.analysis.modes import held_motor_modes
from flexjoint.analysis.vibration import residual_transform_of
from flexjoint.errors import (
    DoubtfulSettingWarning,
    InvalidParameterError,
    check_array,
    check_int,
    check_positive,
)
from flexjoint.models.arm import perturbed_arm

__all__ = [
    "PathModes",
    "modes_along_path",
    "loop_link_modes",
    "ClosedLoopModes",
    "closed_loop_modes",
    "ArmResidual",
    "simulated_residual",
    "modal_residual",
    "modal_bounds",
    "perturbed_arm",
    "motor_rate_transform",
    "make_arm_controller",
    "RESIDUAL_METHODS",
    "MODAL_MODELS",
]

#: ``method=`` of :func:`modal_residual`
RESIDUAL_METHODS = ("window", "bound")


# ------------------------------------------------------------------------------------ helpers
def _check_arm(arm, name: str = "arm"):
    for attr in ("links", "K", "n_joints", "static_motor_angle"):
        if not hasattr(arm, attr):
            raise InvalidParameterError(
                f"{name} must be an ElasticJointArm (ElasticJointArm.from_robot('planar2')), "
                f"got {type(arm).__name__}")
    return arm


def _pose(arm, q, name: str = "q") -> np.ndarray:
    q = check_array(name, q, ndim=1)
    if q.shape != (arm.n_joints,):
        raise InvalidParameterError(
            f"{name} must have {arm.n_joints} values (one per joint of {arm.name}), got "
            f"{q.size}")
    return q


def _plan_parts(plan):
    """``(link_plan, motor_reference, feedforward, duration_s)`` of an ArmPlan."""
    for attr in ("link_plan", "motor_reference"):
        if not hasattr(plan, attr):
            raise InvalidParameterError(
                f"plan must be an ArmPlan (flexjoint.optimize.arm_problem), got "
                f"{type(plan).__name__}")
    ff = getattr(plan, "feedforward", "none")
    dur = float(getattr(plan, "duration_s", float("nan")))
    if not math.isfinite(dur):
        dur = float(getattr(plan.motor_reference, "t_f", plan.link_plan.t_f))
    return plan.link_plan, plan.motor_reference, ff, dur


# ----------------------------------------------------------------------------- path modes
@dataclass(frozen=True)
class PathModes:
    """Held-motor modes at the poses of a plan.

    Attributes
    ----------
    t : ndarray, shape (m,)
        Times [s].
    q : ndarray, shape (m, n)
        Plan poses ``q_d(t)`` [rad].
    frequencies_hz : ndarray, shape (m, n)
        Ascending mode frequencies at each pose [Hz] (NaN where unstable).
    shapes : ndarray, shape (m, n, n)
        ``shapes[j, :, k]``: mode ``k`` at pose ``j`` (M-orthonormal).
    stable : ndarray of bool, shape (m,)
    loop_frequencies_hz, loop_damping : ndarray, shape (m, n), or None
        With ``loop=``: the link modes of the linearised arm + motor PD loop at each pose
        (the ``n`` oscillatory modes whose motion is most on the link side, ascending)
        [Hz] and their damping ratios [-].

    Examples
    --------
    >>> import numpy as np
    >>> import flexjoint as fj
    >>> arm = fj.ElasticJointArm.from_robot("planar2")
    >>> plan = fj.joint_plan("quintic", np.radians([0, 0]), np.radians([60, -30]), 1.5)
    >>> modes = fj.modes_along_path(arm, plan, n=5)
    >>> modes.t.shape, modes.frequencies_hz.shape                 # [s], [Hz] (time x mode)
    ((5,), (5, 2))
    """

    t: np.ndarray
    q: np.ndarray
    frequencies_hz: np.ndarray
    shapes: np.ndarray
    stable: np.ndarray
    loop_frequencies_hz: np.ndarray | None = None
    loop_damping: np.ndarray | None = None

    @property
    def variation(self) -> np.ndarray:
        """Per mode ``(max − min)/min`` of the frequency along the path [-]."""
        f = self.frequencies_hz
        return (np.nanmax(f, axis=0) - np.nanmin(f, axis=0)) / np.nanmin(f, axis=0)

    def to_dict(self) -> dict:
        """Plain-data form (JSON friendly; keys carry their units).

        Returns
        -------
        dict
            ``t_s``, ``q_rad``, ``frequencies_hz`` (one row per time, ``None`` for a
            non-finite value), ``stable``, and with a motor loop ``loop_frequencies_hz`` and
            ``loop_damping``.

        Examples
        --------
        >>> import numpy as np
        >>> import flexjoint as fj
        >>> arm = fj.ElasticJointArm.from_robot("planar2")
        >>> plan = fj.joint_plan("quintic", np.radians([0, 0]), np.radians([60, -30]), 1.5)
        >>> d = fj.modes_along_path(arm, plan, n=5).to_dict()
        >>> sorted(d), len(d["t_s"])
        (['frequencies_hz', 'q_rad', 'stable', 't_s'], 5)
        """
        out = {"t_s": self.t.tolist(), "q_rad": self.q.tolist(),
               "frequencies_hz": [[None if not np.isfinite(v) else float(v) for v in row]
                                  for row in self.frequencies_hz],
               "stable": [bool(v) for v in self.stable]}
        if self.loop_frequencies_hz is not None:
            out["loop_frequencies_hz"] = self.loop_frequencies_hz.tolist()
            out["loop_damping"] = self.loop_damping.tolist()
        return out


def loop_link_modes(arm, q, loop="pd-feedforward", *, model=None):
    """Link modes of ``arm`` in a motor PD loop at poses ``q`` (m, n) or (n,).

    The linearised arm + motors of :func:`modal_residual` ``loop=`` (``loop`` as there;
    gains on ``model``, default ``arm``); of its ``4n`` modes, the ``n`` oscillatory ones
    whose motion is most on the link side (``|δ|² / (|δ|² + |ε|²)`` of the eigenvector).
    Returns ``(frequencies_hz, damping_ratios)``, each ``(m, n)`` (or ``(n,)``), ascending.
    """
    _check_arm(arm)
    model = arm if model is None else _check_arm(model, "model")
    gains = _loop_gains(loop, model)
    if gains is None:
        raise InvalidParameterError("loop_link_modes needs a loop (got None)")
    qq = np.atleast_2d(np.asarray(q, dtype=float))
    n = arm.n_joints
    A, _Minv, _K = _loop_state_matrices(arm, qq, *gains)
    lam, V = np.linalg.eig(A)
    link = np.sum(np.abs(V[:, :n, :]) ** 2, axis=1)
    motor = np.sum(np.abs(V[:, n:2 * n, :]) ** 2, axis=1)
    score = np.where(lam.imag > 0.0, link / (link + motor), -1.0)
    pick = np.argsort(-score, axis=1)[:, :n]
    sel = np.take_along_axis(lam, pick, axis=1)
    order = np.argsort(sel.imag, axis=1)
    sel = np.take_along_axis(sel, order, axis=1)
    f, z = sel.imag / (2.0 * np.pi), -sel.real / np.abs(sel)
    return (f[0], z[0]) if np.ndim(q) == 1 else (f, z)


def modes_along_path(arm, link_plan, t=None, *, n: int = 50, loop=None) -> PathModes:
    """Held-motor modes of ``arm`` at ``q_d(t)`` along a link plan.

    Parameters
    ----------
    arm : ElasticJointArm
    link_plan : JointSpacePlan or object with ``evaluate(t, order)`` and ``t_f``
        The link plan ``q_d(t)``.
    t : array_like, optional
        Times [s] (default: ``n`` points over ``[0, t_f]``).
    n : int
        Number of times when ``t`` is not given (>= 2).
    loop : None, "pd-feedforward", MotorPDFeedforward or (kp, kd)
        Also the link modes in that motor PD loop (:func:`loop_link_modes`).

    Returns
    -------
    PathModes
        Times [s], poses [rad] and the held-motor mode frequencies [Hz] along the plan.

    Examples
    --------
    >>> import numpy as np
    >>> import flexjoint as fj
    >>> arm = fj.ElasticJointArm.from_robot("planar2")
    >>> plan = fj.joint_plan("quintic", np.radians([0, 0]), np.radians([60, -30]), t_f=1.5)
    >>> fj.modes_along_path(arm, plan).frequencies_hz[[0, -1]].round(2)   # start, goal
    array([[ 2.61, 12.42],
           [ 2.61, 10.99]])
    """
    _check_arm(arm)
    if t is None:
        n = check_int("n", n, minimum=2)
        t = np.linspace(0.0, float(link_plan.t_f), n)
    else:
        t = check_array("t", t, ndim=1)
    q = np.asarray(link_plan.evaluate(t, 0)[0], dtype=float).reshape(t.size, arm.n_joints)
    modes = [held_motor_modes(arm, qi) for qi in q]
    lf = lz = None
    if loop is not None:
        lf, lz = loop_link_modes(arm, q, loop)
    return PathModes(t=t.copy(), q=q, frequencies_hz=np.array([m.frequencies_hz for m in modes]),
                     shapes=np.array([m.shapes for m in modes]),
                     stable=np.array([m.stable for m in modes]), loop_frequencies_hz=lf,
                     loop_damping=lz)


# ----------------------------------------------------------------------- closed-loop modes
def make_arm_controller(name, model, goal, reference=None):
    """A controller by name (:data:`~flexjoint.optimize.arm_problem.CONTROLLERS`) for ``model``.

    ``"fixed-time"`` and ``"finite-time"``: the NTSMC laws with their default gains (the
    doubtful-setting warning of the paper's gains is silenced); ``"pd-gravity"``:
    :meth:`PDGravity.for_arm` regulating to ``goal``; ``"pd-feedforward"``:
    :meth:`MotorPDFeedforward.for_arm` (collocated motor PD, ``K_p = 10 K̂``, ζ = 0.7, plus
    ``reference.torque(t)``, the plan's nominal feed-forward; without a reference: at rest on
    ``goal``, i.e. the gravity torque there). A Controller instance is
    returned as is; ``"open-loop"`` has no controller (``None``).
    """
    from flexjoint.control.base import Controller

    if isinstance(name, Controller):
        return name
    if name == "open-loop":
        return None
    from flexjoint.control.finite_time import FiniteTimeNTSMC
    from flexjoint.control.fixed_time import FixedTimeNTSMC
    from flexjoint.control.pd_gravity import PDGravity

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        if name == "fixed-time":
            from flexjoint.control.fixed_time import ARM_XI

            return FixedTimeNTSMC(xi=ARM_XI)
        if name == "finite-time":
            return FiniteTimeNTSMC()
        if name == "pd-gravity":
            return PDGravity.for_arm(model, goal)
        if name == "pd-feedforward":
            from flexjoint.control.pd_feedforward import MotorPDFeedforward

            if reference is None or not callable(getattr(reference, "torque", None)):
                # no plan: regulate at rest on ``goal`` (feed-forward = the gravity torque)
                from flexjoint.trajectories.arm_feedforward import ArmMotorReference
                from flexjoint.trajectories.joint_space import joint_plan

                g = np.asarray(goal, dtype=float)
                reference = ArmMotorReference(model, joint_plan("quintic", g, g, 1.0),
                                              "static")
            return MotorPDFeedforward.for_arm(model, reference)
    raise InvalidParameterError(
        f"controller must be a Controller or one of fixed-time, finite-time, pd-gravity, "
        f"pd-feedforward, open-loop, got {name!r}")


@dataclass(frozen=True)
class ClosedLoopModes:
    """Linearised closed loop about a rest pose.

    Attributes
    ----------
    q : ndarray (n,)
        Rest pose [rad].
    controller : str
        The controller's name.
    linearizable : bool
        ``False`` when the law has no linearisation at zero error (fractional powers): then
        ``eigenvalues``, ``frequencies_hz`` and ``damping_ratios`` are ``None``.
    message : str
        Why not, or a short summary.
    eigenvalues : ndarray (4n + n·n_states,) complex or None
        Eigenvalues of the Jacobian [1/s], sorted by ``|λ|``.
    frequencies_hz : ndarray or None
        ``|Im λ| / 2π`` of the oscillatory eigenvalues (one per complex pair, ``Im λ > 0``)
        [Hz], ascending.
    damping_ratios : ndarray or None
        ``−Re λ / |λ|`` of those pairs [-].
    jacobian : ndarray or None
        The closed-loop Jacobian (state order ``q, q̇, θ, θ̇, z``).
    held_motor_hz : ndarray (n,)
        The held-motor frequencies at ``q`` [Hz] (what the links see with ideal motor
        tracking), always given.

    Examples
    --------
    >>> import numpy as np
    >>> import flexjoint as fj
    >>> arm = fj.ElasticJointArm.from_robot("planar2")
    >>> fj.closed_loop_modes(arm, np.radians([30, 0])).stable
    True
    """

    q: np.ndarray
    controller: str
    linearizable: bool
    message: str
    eigenvalues: np.ndarray | None
    frequencies_hz: np.ndarray | None
    damping_ratios: np.ndarray | None
    jacobian: np.ndarray | None
    held_motor_hz: np.ndarray

    @property
    def stable(self) -> bool | None:
        """All eigenvalues in the open left half plane (None if not linearisable)."""
        if self.eigenvalues is None:
            return None
        return bool(np.all(self.eigenvalues.real < 0.0))

    def to_dict(self) -> dict:
        """Plain-data form (JSON friendly; complex eigenvalues as ``[re, im]`` pairs).

        Returns
        -------
        dict
            ``q_rad``, ``controller``, ``linearizable``, ``message``, ``frequencies_hz``,
            ``damping_ratios``, ``eigenvalues``, ``held_motor_hz`` and ``stable``.

        Examples
        --------
        >>> import numpy as np
        >>> import flexjoint as fj
        >>> arm = fj.ElasticJointArm.from_robot("planar2")
        >>> d = fj.closed_loop_modes(arm, np.radians([30, 0])).to_dict()
        >>> d["linearizable"], [round(f, 2) for f in d["frequencies_hz"]]   # [Hz]
        (True, [1.46, 8.99, 12.54])
        """
        def lst(a):
            return None if a is None else [float(v) for v in a]

        return {"q_rad": lst(self.q), "controller": self.controller,
                "linearizable": self.linearizable, "message": self.message,
                "frequencies_hz": lst(self.frequencies_hz),
                "damping_ratios": lst(self.damping_ratios),
                "eigenvalues": None if self.eigenvalues is None else
                [[float(v.real), float(v.imag)] for v in self.eigenvalues],
                "stable": self.stable, "held_motor_hz": lst(self.held_motor_hz)}


def _closed_loop_rhs(plant, model, controller, q):
    """``f(y)`` of the closed loop at rest reference ``θ_s(q)``; ``y = (x, z)``."""
    from flexjoint.control.error_system import error_system

    n = plant.n_joints
    ns = int(controller.n_states)
    theta_s = model.static_motor_angle(q)
    ref = np.stack([theta_s, np.zeros(n), np.zeros(n)])
    _K, B = model.motor_model()

    def f(y):
        x = y[:4 * n]
        z = y[4 * n:].reshape(n, ns)
        e1, e2, ph = error_system(model, x, ref)
        u, z_dot, _sig = controller.law(0.0, e1, e2, ph, z)
        tau = -B * np.asarray(u, dtype=float)
        dx = plant.dynamics(0.0, x, tau)
        return np.concatenate([dx, np.asarray(z_dot, dtype=float).reshape(-1)])

    q_rest = q if plant is model else _link_equilibrium(plant, theta_s, q)
    z = np.zeros(n)
    y0 = np.concatenate([q_rest, z, theta_s, z, np.zeros(n * ns)])
    return f, y0


def _jacobian(f, y0, h):
    m = y0.size
    J = np.empty((m, m))
    for j in range(m):
        e = np.zeros(m)
        e[j] = h * max(1.0, abs(y0[j]))
        J[:, j] = (f(y0 + e) - f(y0 - e)) / (2.0 * e[j])
    return J


def closed_loop_modes(arm, q, controller="pd-gravity", *, model=None, step: float = 1e-6,
                      rtol_linear: float = 1e-4) -> ClosedLoopModes:
    """Linearise the closed loop about the rest equilibrium at ``q``.

    Parameters
    ----------
    arm : ElasticJointArm
        The plant.
    q : array_like (n,)
        Rest link pose [rad]; the reference is the static motor angle ``q + K⁻¹ g(q)``
        (constant), the plant starts at :meth:`~ElasticJointArm.rest_state`.
    controller : Controller or str
        A law (one per joint) or a name of :func:`make_arm_controller` (``"pd-gravity"``
        regulates to ``q``). ``"open-loop"`` is rejected (no loop to linearise).
    model : ElasticJointArm, optional
        What the controller believes (default: ``arm``).
    step : float
        Relative central-difference step of the Jacobian [-].
    rtol_linear : float
        The Jacobian is taken at ``step`` and ``step/100``; if they differ by more than
        this (relative, Frobenius norm) the law is declared not linearisable.

    Returns
    -------
    ClosedLoopModes

    Raises
    ------
    InvalidParameterError
        ``q`` is not an equilibrium of the closed loop (e.g. a PD + gravity law built for
        another pose).

    Examples
    --------
    >>> import numpy as np
    >>> import flexjoint as fj
    >>> arm = fj.ElasticJointArm.from_robot("planar2")
    >>> modes = fj.closed_loop_modes(arm, np.radians([30, 0]))       # PD + gravity
    >>> modes.stable, modes.frequencies_hz.round(2).tolist()         # [Hz]
    (True, [1.46, 8.99, 12.54])
    >>> modes.held_motor_hz.round(2).tolist()                         # ideal motors [Hz]
    [2.57, 12.37]
    >>> fj.closed_loop_modes(arm, np.radians([30, 0]), "fixed-time").linearizable
    False
    """
    _check_arm(arm)
    model = arm if model is None else _check_arm(model, "model")
    q = _pose(arm, q)
    step = check_positive("step", step)
    if isinstance(controller, str) and controller == "open-loop":
        raise InvalidParameterError(
            "controller 'open-loop' has no feedback loop to linearise; use fixed-time, "
            "finite-time, pd-gravity or a Controller")
    ctrl = make_arm_controller(controller, model, q)
    f, y0 = _closed_loop_rhs(arm, model, ctrl, q)
    held = held_motor_modes(arm, q).frequencies_hz
    f0 = f(y0)
    scale = max(1.0, float(np.max(np.abs(arm.K / arm.B))))
    if np.max(np.abs(f0)) > 1e-8 * scale:
        raise InvalidParameterError(
            f"q = {np.degrees(q).round(6).tolist()} deg is not a rest equilibrium of the closed "
            f"loop with {ctrl.name} (|f| = {np.max(np.abs(f0)):.3g}); build the controller for "
            "this pose (PDGravity.for_arm(model, q)) or pass the controller's name")
    J1 = _jacobian(f, y0, step)
    J2 = _jacobian(f, y0, step / 100.0)
    change = float(np.linalg.norm(J1 - J2) / max(np.linalg.norm(J2), 1e-300))
    if not np.all(np.isfinite(J2)) or change > rtol_linear:
        msg = (f"the {ctrl.name} law has no linearisation at zero error: its finite-difference "
               f"Jacobian changes by {change:.3g} (relative) when the step shrinks 100x "
               "(fractional powers of the errors, slope ~ h^(alpha-1)); no linear modes. With "
               "exact motor tracking the links oscillate at the held-motor frequencies "
               f"{[round(float(v), 4) for v in held]} Hz")
        return ClosedLoopModes(q=q, controller=ctrl.name, linearizable=False, message=msg,
                               eigenvalues=None, frequencies_hz=None, damping_ratios=None,
                               jacobian=None, held_motor_hz=held)
    lam = np.linalg.eigvals(J2)
    lam = lam[np.argsort(np.abs(lam))]
    osc = lam[lam.imag > 1e-9 * np.maximum(1.0, np.abs(lam))]
    osc = osc[np.argsort(osc.imag)]
    freqs = osc.imag / (2.0 * np.pi)
    zeta = -osc.real / np.abs(osc)
    stable = bool(np.all(lam.real < 0.0))
    msg = (f"{ctrl.name}: {freqs.size} oscillatory pairs, "
           f"{'stable' if stable else 'NOT stable'} (max Re λ = {lam.real.max():.3g} 1/s)")
    return ClosedLoopModes(q=q, controller=ctrl.name, linearizable=True, message=msg,
                           eigenvalues=lam, frequencies_hz=freqs, damping_ratios=zeta,
                           jacobian=J2, held_motor_hz=held)


# ------------------------------------------------------------------------ residual vibration
@dataclass
class ArmResidual:
    """Residual vibration of an arm plan (simulated or modal estimate).

    Attributes
    ----------
    residual_rad : float
        Largest per-joint amplitude [rad].
    per_joint_rad : ndarray (n,)
        Amplitude of ``q_i − goal_i`` over the window (half peak-to-peak) [rad].
    method : str
        ``"simulation"``, ``"modal-window"`` or ``"modal-bound"``.
    window_s : (float, float)
        ``[duration_s, duration_s + settle]`` [s].
    offset_rad : ndarray (n,) or None
        Centre of the oscillation minus the goal (simulation only) [rad].
    frequencies_hz : ndarray or None
        Held-motor frequencies at the pose of the estimate (modal only) [Hz].
    modal_amplitudes_rad : ndarray or None
        ``|C_k|``: amplitude of each modal coordinate (modal only) [rad·√(kg·m²)].
    success : bool
    message : str
    info : dict
        Extra data (controller, backend, peak torque, pose, time series...).

    Examples
    --------
    >>> import numpy as np
    >>> import flexjoint as fj
    >>> arm = fj.ElasticJointArm.from_robot("planar2")
    >>> move = fj.ArmMove(arm, np.radians([0, 0]), np.radians([60, -30]), t_f=1.5)
    >>> res = fj.modal_residual(arm, fj.plan_quintic(move))
    >>> res.success, res.per_joint_rad.shape                       # [rad] per joint
    (True, (2,))
    """

    residual_rad: float
    per_joint_rad: np.ndarray
    method: str
    window_s: tuple[float, float]
    offset_rad: np.ndarray | None = None
    frequencies_hz: np.ndarray | None = None
    modal_amplitudes_rad: np.ndarray | None = None
    success: bool = True
    message: str = ""
    info: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """Plain-data form (JSON friendly; keys carry their units).

        Returns
        -------
        dict
            The attributes as numbers and lists; of ``info`` only its plain values
            (numbers, strings, lists).

        Examples
        --------
        >>> import numpy as np
        >>> import flexjoint as fj
        >>> arm = fj.ElasticJointArm.from_robot("planar2")
        >>> move = fj.ArmMove(arm, np.radians([0, 0]), np.radians([60, -30]), t_f=1.5)
        >>> d = fj.modal_residual(arm, fj.plan_quintic(move)).to_dict()
        >>> d["method"], d["window_s"], len(d["per_joint_rad"])
        ('modal-window', [1.5, 3.0], 2)
        """
        def lst(a):
            return None if a is None else [float(v) for v in np.ravel(a)]

        keep = {k: v for k, v in self.info.items()
                if isinstance(v, (int, float, str, bool, type(None), list))}
        return {"residual_rad": float(self.residual_rad), "per_joint_rad": lst(self.per_joint_rad),
                "method": self.method, "window_s": list(self.window_s),
                "offset_rad": lst(self.offset_rad), "frequencies_hz": lst(self.frequencies_hz),
                "modal_amplitudes_rad": lst(self.modal_amplitudes_rad),
                "success": self.success, "message": self.message, "info": keep}


def _half_p2p(dev):
    return 0.5 * (dev.max(axis=0) - dev.min(axis=0))


def _link_equilibrium(arm, theta, q_guess):
    """Links at rest for motors held at ``theta``: solve ``K(θ − q) = g(q)`` (Newton)."""
    q = np.array(q_guess, dtype=float)
    K = np.diag(arm.K)
    for _ in range(50):
        r = arm.K * (theta - q) - arm.links.gravity(q)
        Jr = -K - arm.links.gravity_jacobian(q)
        dq = np.linalg.solve(Jr, -r)
        q = q + dq
        if np.max(np.abs(dq)) < 1e-14:
            break
    return q


def _motor_command(model, motor_reference, feedforward, t, order):
    """What the motor tracks (``θ_d`` and derivatives) including the driver's static term."""
    th = np.asarray(motor_reference.evaluate(t, order), dtype=float)
    if feedforward == "static":
        extra = model.links.gravity_derivatives(np.asarray(motor_reference.evaluate(t, 2)))
        th = th + extra[:order + 1] / model.K
    elif feedforward != "none":
        raise InvalidParameterError(
            f"plan.feedforward must be 'none' or 'static' for an arm plan, got {feedforward!r}")
    return th


def _open_loop(plant, model, link_plan, motor_reference, feedforward, x0, t_out, rtol, atol):
    """Replay the nominal feed-forward torque of the reference without feedback (DOP853)."""
    from scipy.integrate import solve_ivp

    def tau_ff(t):
        if hasattr(motor_reference, "torque") and feedforward == "none":
            return np.asarray(motor_reference.torque(np.asarray(t)), dtype=float)
        th = _motor_command(model, motor_reference, feedforward, np.asarray(t), 2)
        qd = np.asarray(link_plan.evaluate(np.asarray(t), 0)[0], dtype=float)
        return model.B * th[2] + model.K * (th[0] - qd) + model.F_m * th[1]

    def rhs(t, x):
        return plant.dynamics(t, x, tau_ff(t))

    sol = solve_ivp(rhs, (float(t_out[0]), float(t_out[-1])), x0, method="DOP853",
                    t_eval=t_out, rtol=rtol, atol=atol)
    if not sol.success:
        raise InvalidParameterError(f"open-loop replay failed: {sol.message}")
    tau = np.array([tau_ff(ti) for ti in t_out])
    return sol.y.T, tau, "scipy-DOP853 (open loop)"


#: the PD gains of the open-loop replay on the compiled backend: the smallest positive
#: normal float, so ``k_p e1 + k_d e2`` is below the last bit of every torque (it underflows)
#: and the motor PD + feed-forward law is the feed-forward torque alone
_OPEN_LOOP_GAIN = float(np.finfo(float).tiny)


def _open_loop_compiled(plant, model, mref, ff, x0, t1, dt, rtol, atol, solver):
    """The open-loop replay through :func:`flexjoint.simulate` on the compiled adaptive arm
    backend, or ``None`` when it does not run this case (then :func:`_open_loop`, scipy).

    The feed-forward ``τ_ff = B̂ θ̈_d + K̂(θ_d − q_d) + F̂_m θ̇_d`` of the motor reference is the
    :class:`~flexjoint.control.pd_feedforward.MotorPDFeedforward` law with PD gains of
    :data:`_OPEN_LOOP_GAIN` (numerically nothing), continuous (``sample_time=0``: the replay is
    not sampled), computed in the kernel (closed form for planar2, the compiled RNEA for a
    URDF chain) instead of in Python at every right-hand side. A replay that runs away (a
    link more than π off its plan: the driver's envelope) is returned with its arrays NaN from
    there and the message saying so; the residual is then not finite (reported as diverged).
    Returns ``(t, x, tau, backend, message)``.
    """
    from flexjoint.control.pd_feedforward import MotorPDFeedforward
    from flexjoint.simulation import simulate

    if ff != "none" or not callable(getattr(mref, "torque", None)) or solver not in (
            "auto", "arm-compiled"):
        return None
    g = np.full(plant.n_joints, _OPEN_LOOP_GAIN)
    ctrl = MotorPDFeedforward(kp=g, kd=g, motor_inertia=model.B, reference=mref,
                              sample_time=0.0)
    try:
        res = simulate(plant, ctrl, mref, t_span=(0.0, t1 + 2.0 * dt), model=model, x0=x0,
                       feedforward="none", dt=dt, rtol=rtol, atol=atol,
                       solver="arm-compiled", on_failure="flag")
    except InvalidParameterError as exc:
        if "cannot run this problem" in str(exc):
            return None
        raise
    tau = res.per_joint("tau")
    return (res.t, res.x, tau, f"{res.metadata.get('integrator')} (open loop)",
            res.message)


def _ideal_motor(plant, model, mref, ff, x0, t_out, rtol, atol):
    """Links driven by motors that follow ``θ_d`` exactly (the modal estimate's motion model)."""
    from scipy.integrate import solve_ivp

    n = plant.n_joints

    def rhs(t, y):
        th = _motor_command(model, mref, ff, np.asarray(t), 1)
        q, qd = y[:n], y[n:]
        spring = plant.K * (th[0] - q) + plant.D * (th[1] - qd) - plant.D_l * qd
        return np.concatenate([qd, plant.links.acceleration(q, qd, spring)])

    sol = solve_ivp(rhs, (float(t_out[0]), float(t_out[-1])), x0[:2 * n], method="DOP853",
                    t_eval=t_out, rtol=rtol, atol=atol)
    if not sol.success:
        raise InvalidParameterError(f"ideal-motor simulation failed: {sol.message}")
    th = _motor_command(model, mref, ff, t_out, 2)
    y = sol.y.T
    x = np.concatenate([y, th[0], th[1]], axis=-1)
    spring = plant.K * (th[0] - y[:, :n]) + plant.D * (th[1] - y[:, n:])
    tau = plant.B * th[2] + spring + plant.F_m * th[1]
    return x, tau, "scipy-DOP853 (ideal motor)"


def _urdf_links_differ(plant, model) -> bool:
    """Both URDF links but not the same inertias (e.g. a payload-scaled plant)."""
    a, b = plant.links, model.links
    if a is b or not (hasattr(a, "payload_scale") and hasattr(b, "payload_scale")):
        return False
    return a.payload_scale != b.payload_scale or a.path != b.path


def _tracking_model(plant, model):
    """An arm whose motor drift is the plant's and whose references are the model's, or None.

    With the plant's stiffness a uniform multiple ``s`` of the model's (``B``, ``F_m`` equal),
    the model with ``K, D, D_l`` and every link mass scaled by ``s`` has the plant's motor
    drift ``B⁻¹[K(θ−q) + D(θ̇−q̇) + F_m θ̇]`` and the model's ``K⁻¹ τ_l`` and ``K⁻¹ g``: a
    fixed-time NTSMC on it tracks the model's motor reference exactly on the plant (the
    ideal-motor motion model at compiled speed). Closed-form links only.
    """
    from flexjoint.models.links import Planar2Links, SingleLink

    if not np.allclose(plant.B, model.B, rtol=1e-14) or not np.allclose(plant.F_m, model.F_m,
                                                                          rtol=1e-14):
        return None
    ratio = plant.K / model.K
    s = float(ratio[0])
    if not np.allclose(ratio, s, rtol=1e-14, atol=0.0):
        return None
    if not np.allclose(plant.D, s * model.D, rtol=1e-14, atol=1e-300):
        return None
    links = model.links
    if s == 1.0:
        scaled = links
    elif isinstance(links, Planar2Links):
        scaled = Planar2Links(m1=links.m1 * s, m2=links.m2 * s, l1=links.l1, l2=links.l2,
                              g0=links.g0)
    elif isinstance(links, SingleLink):
        scaled = SingleLink(J_l=links.J_l * s, Mgl=links.Mgl * s)
    else:
        return None
    return model.replace(links=scaled, K=plant.K, D=plant.D, D_l=model.D_l * s,
                         name=f"{model.name}[tracking]")


def simulated_residual(move_or_arm, plan, *, controller=None, arm=None, goal=None,
                       settle: float | None = None, dt: float | None = None,
                       rtol: float = 1e-9, atol: float = 1e-11, solver: str = "auto",
                       keep_series: bool = False, fit_modes: bool = False,
                       sample_time: float | None = None) -> ArmResidual:
    """Residual vibration of ``plan`` by nonlinear simulation (the definition).

    ``sample_time`` [s]: the sample time of the closed-loop controller (default: the
    controller's own, 5e-4 s = 2 kHz; 0 = the continuous loop).

    Parameters
    ----------
    move_or_arm : ArmMove or ElasticJointArm
        The move (nominal arm, goal, settle time, controller) or just the nominal arm.
    plan : ArmPlan
        The plan (its ``motor_reference`` is what the controller tracks, with
        ``plan.feedforward`` passed to :func:`flexjoint.simulate`).
    controller : Controller or str, optional
        Default: the move's controller (``"fixed-time"`` with an arm). ``"open-loop"``
        replays the nominal feed-forward torque without feedback (scipy DOP853);
        ``"ideal-motor"`` imposes ``θ = θ_d`` exactly and integrates the nonlinear links
        (the motion model of the modal estimate, whatever the plant's mismatch; the torque
        reported is what the motors would need).
    arm : ElasticJointArm, optional
        The true plant (default: the nominal arm), e.g. :func:`perturbed_arm`.
    goal : array_like (n,), optional
        Link goal [rad] (default: the move's goal, or the link plan's end).
    settle : float, optional
        Length of the measurement window after ``plan.duration_s`` [s] (default: the move's
        ``settle``, 1.5 s with an arm).
    dt : float, optional
        Output spacing (and fixed step of the RK4 backends) [s]; default 1e-4 s for the
        finite-time NTSMC (fixed step), 1e-3 s otherwise.
    rtol, atol : float
        Tolerances of the adaptive backends.
    solver : str
        ``solver=`` of :func:`flexjoint.simulate`.
    keep_series : bool
        Keep ``t``, ``q`` and ``tau`` in ``info``.
    fit_modes : bool
        Fit ``q_i − goal_i ≈ c_i + Σ_k Re(A_ik e^{iω_k t})`` over the window with the
        plant's held-motor frequencies at the goal (linear least squares) and keep the
        complex ``A`` (joint × mode) as ``info["contributions"]`` (the simulated counterpart
        of the modal estimate's contributions).
    sample_time : float, optional
        Sample time of the controller [s] (zero-order hold); default: the controller's own
        (5e-4 s for the named laws), ``0`` = the continuous-time idealisation.

    Returns
    -------
    ArmResidual
        ``info`` has ``controller``, ``backend``, ``peak_motor_torque_Nm`` (per joint) and
        ``saturated``.

    Examples
    --------
    >>> import numpy as np
    >>> import flexjoint as fj
    >>> arm = fj.ElasticJointArm.from_robot("planar2")
    >>> move = fj.ArmMove(arm, np.radians([0, 0]), np.radians([60, -30]), t_f=1.5)
    >>> res = fj.simulated_residual(move, fj.plan_quintic(move), settle=0.5)
    >>> res.info["controller"], res.window_s                          # window [s]
    ('pd-feedforward', (1.5, 2.0))
    >>> f"{res.residual_rad * 1e3:.1f} mrad"
    '4.4 mrad'
    """
    from flexjoint.simulation import simulate

    if hasattr(move_or_arm, "goal") and hasattr(move_or_arm, "arm"):
        move = move_or_arm
        nominal = move.arm
        goal = move.goal if goal is None else goal
        settle = move.settle if settle is None else settle
        controller = move.controller if controller is None else controller
    else:
        nominal = _check_arm(move_or_arm, "move_or_arm")
        controller = "fixed-time" if controller is None else controller
        settle = 1.5 if settle is None else settle
    link_plan, mref, ff, dur = _plan_parts(plan)
    model = getattr(mref, "arm", None)
    if model is None or not hasattr(model, "links"):
        model = nominal
    plant = model if arm is None else _check_arm(arm)
    goal = _pose(model, np.asarray(link_plan.end, dtype=float) if goal is None else goal,
                 "goal")
    settle = check_positive("settle", settle, unit="s")
    ideal = isinstance(controller, str) and controller == "ideal-motor"
    ctrl = None if ideal else make_arm_controller(controller, model, goal, mref)
    if ctrl is not None and sample_time is not None:
        ctrl = ctrl.with_sample_time(sample_time)
    if dt is None:
        dt = 1e-4 if getattr(ctrl, "name", "") == "finite-time" else 1e-3
    t1 = dur + settle
    th0 = _motor_command(model, mref, ff, np.zeros(()), 1)
    q_start = np.asarray(link_plan.evaluate(np.zeros(()), 0)[0], dtype=float)
    q0 = _link_equilibrium(plant, th0[0], q_start)
    x0 = np.concatenate([q0, np.zeros(plant.n_joints), th0[0], np.zeros(plant.n_joints)])
    track = (_tracking_model(plant, model)
             if ideal and ff in ("none", "static") and not _urdf_links_differ(plant, model)
             else None)
    if track is not None:
        from flexjoint.trajectories.arm_feedforward import ArmMotorReference

        if isinstance(mref, ArmMotorReference):
            ref2 = ArmMotorReference(track, mref.plan, mref.mode)
        elif track.links is model.links:
            ref2 = mref
        else:
            ref2 = None      # a reference computed on the model that cannot be re-derived
        if ref2 is not None:
            ctrl = make_arm_controller("fixed-time", track, goal)
            if sample_time is not None:
                ctrl = ctrl.with_sample_time(sample_time)
            model = track
            mref = ref2
    opened = None
    if ctrl is None and not ideal:
        opened = _open_loop_compiled(plant, model, mref, ff, x0, t1, dt, rtol, atol, solver)
    if opened is not None:
        t, x, tau, backend, message = opened
    elif ctrl is None:
        t_out = np.linspace(0.0, t1, int(round(t1 / dt)) + 1)
        if ideal:
            x, tau, backend = _ideal_motor(plant, model, mref, ff, x0, t_out, rtol, atol)
        else:
            x, tau, backend = _open_loop(plant, model, link_plan, mref, ff, x0, t_out, rtol,
                                         atol)
        t = t_out
        message = "ok"
    else:
        step = dt
        # (a payload-scaled URDF plant: the compiled backend packs the plant's and the model's
        # chains separately, so the model's motor reference is the nominal payload's)
        save = max(1, int(round(1e-3 / step))) if step < 1e-3 else 1
        # two steps past the window: the compiled adaptive backend can leave its very last
        # output sample unfilled when n·dt rounds past t1 (seen with t1 = 2.3 s, dt = 1 ms)
        res = simulate(plant, ctrl, mref, t_span=(0.0, t1 + 2.0 * dt), model=model, x0=x0,
                          feedforward=ff, dt=dt, rtol=rtol, atol=atol, solver=solver,
                          save_every=save)
        t, x = res.t, res.x
        tau = res.per_joint("tau")
        backend = res.metadata.get("integrator")
        if ideal:
            backend = f"{backend} (ideal motor: fixed-time NTSMC with the plant's motor drift)"
        message = res.message
    n = plant.n_joints
    keep = t <= t1 + 1e-9
    t, x, tau = t[keep], x[keep], tau[keep]
    win = t >= dur - 1e-12
    dev = x[win, :n] - goal
    amp = _half_p2p(dev)
    offset = 0.5 * (dev.max(axis=0) + dev.min(axis=0))
    lim = plant.torque_limit
    info: dict[str, Any] = {
        "controller": ("ideal-motor" if ideal else "open-loop" if ctrl is None
                       else ctrl.name), "backend": backend,
        "peak_motor_torque_Nm": [float(v) for v in np.abs(tau).max(axis=0)],
        "saturated": bool(np.any(np.abs(tau) > lim)), "plant": plant.name,
        "max_abs_deviation_rad": [float(v) for v in np.abs(dev).max(axis=0)]}
    if keep_series:
        info.update(t=t, q=x[:, :n], tau=tau)
    if fit_modes:
        w = np.sqrt(np.maximum(held_motor_modes(plant, goal).omega_squared, 0.0))
        tw = t[win]
        basis = np.concatenate([np.ones((tw.size, 1)), np.cos(np.outer(tw, w)),
                                -np.sin(np.outer(tw, w))], axis=1)
        coef, *_ = np.linalg.lstsq(basis, dev, rcond=None)
        k = w.size
        info["contributions"] = (coef[1:k + 1] + 1j * coef[k + 1:]).T
    return ArmResidual(residual_rad=float(amp.max()), per_joint_rad=amp, method="simulation",
                       window_s=(dur, t1), offset_rad=offset, success=True, message=message,
                       info=info)


# ---------------------------------------------------------------------- modal estimate
def _gauss_panels(edges, per_panel=8):
    x, w = np.polynomial.legendre.leggauss(per_panel)
    a, b = np.asarray(edges[:-1]), np.asarray(edges[1:])
    mid, half = 0.5 * (a + b), 0.5 * (b - a)
    t = (mid[:, None] + half[:, None] * x[None, :]).ravel()
    wt = (half[:, None] * w[None, :]).ravel()
    return t, wt


def _trajectories(ref):
    trajs = getattr(ref, "trajectories", None)
    if trajs is None:
        return None
    if all(hasattr(tr, "t_f") and hasattr(tr, "start") and hasattr(tr, "end") for tr in trajs):
        return tuple(trajs)
    return None


def _link_transform(trajs, omegas):
    """``F_q[k, j] = ∫ q̇_j e^{−iω_k t} dt`` [rad] of per-joint trajectories (closed form)."""
    out = np.zeros((omegas.size, len(trajs)), dtype=complex)
    for j, tr in enumerate(trajs):
        move = float(tr.end) - float(tr.start)
        if move == 0.0:
            continue
        for k, w in enumerate(omegas):
            out[k, j] = move * residual_transform_of(tr, float(w))
    return out


def _quadrature_transform(model, ref, feedforward, omegas, t_end):
    """``∫₀^T θ̇_d e^{−iωt} dt`` by Gauss-Legendre panels (any reference)."""
    fmax = float(np.max(omegas)) / (2.0 * np.pi)
    n_pan = int(min(20000, max(200, math.ceil(t_end * max(fmax, 1.0) * 4))))
    pts = {0.0, float(t_end)}
    for attr in ("breakpoints",):
        for b in getattr(ref, attr, ()) or ():
            if 0.0 < float(b) < t_end:
                pts.add(float(b))
    for tr in _trajectories(ref) or ():
        if 0.0 < float(tr.t_f) < t_end:
            pts.add(float(tr.t_f))
    knots = sorted(pts)
    edges = np.unique(np.concatenate([np.linspace(a, b, max(2, int(n_pan * (b - a) / t_end) + 1))
                                      for a, b in zip(knots[:-1], knots[1:], strict=True)]))
    t, w = _gauss_panels(edges)
    rate = _motor_command(model, ref, feedforward, t, 1)[1]          # (m, n)
    phase = np.exp(-1j * omegas[:, None] * t[None, :]) * w[None, :]  # (k, m)
    return phase @ rate


def motor_rate_transform(model, motor_reference, feedforward, omegas, *, pose=None,
                         t_end=None) -> np.ndarray:
    """``∫₀^T θ̇_d(t) e^{−iω_k t} dt`` per mode frequency and joint, shape ``(k, n)`` [rad].

    Closed form for per-joint trajectories (``feedforward="none"``), the linearisation at
    ``pose`` (default: the plan's end) for ``feedforward="static"`` and for
    :class:`~flexjoint.trajectories.arm_feedforward.ArmMotorReference` (module docstring);
    Gauss-Legendre quadrature otherwise.
    """
    omegas = np.atleast_1d(np.asarray(omegas, dtype=float))
    from flexjoint.trajectories.arm_feedforward import ArmMotorReference

    mode = None
    ref = motor_reference
    if isinstance(ref, ArmMotorReference):
        mode, base = ref.mode, ref.plan
        if feedforward != "none":
            raise InvalidParameterError(
                "an ArmMotorReference is already a motor reference: use feedforward='none'")
        model = ref.arm
    else:
        mode, base = feedforward, ref
    trajs = _trajectories(base)
    if trajs is None or mode not in ("none", "static", "exact"):
        if t_end is None:
            t_end = float(ref.t_f)
        return _quadrature_transform(model, ref, feedforward, omegas, float(t_end))
    Fq = _link_transform(trajs, omegas)
    if mode == "none":
        return Fq
    q_f = np.array([float(tr.end) for tr in trajs]) if pose is None else np.asarray(pose)
    G = np.asarray(model.links.gravity_jacobian(q_f), dtype=float)
    Kinv = 1.0 / model.K
    eye = np.eye(model.n_joints)
    base_m = eye + Kinv[:, None] * G
    if mode == "static":
        return Fq @ base_m.T
    M = np.asarray(model.links.mass_matrix(q_f), dtype=float)
    out = np.empty_like(Fq)
    for k, w in enumerate(omegas):
        A = base_m + 1j * w * np.diag(Kinv * model.D_l) - w**2 * (Kinv[:, None] * M)
        out[k] = A @ Fq[k]
    return out


# Filon-type quadrature: on each panel the integrand is replaced by its degree-7 interpolant at
# the 8 Gauss-Legendre nodes and integrated against e^{−iωt} exactly (poly_exp_integral), so
# the accuracy does not depend on ω (high modes need no finer grid).
_GL_NODES = 0.5 * (np.polynomial.legendre.leggauss(8)[0] + 1.0)          # on [0, 1]
_LAGRANGE = np.linalg.inv(np.vander(_GL_NODES, 8, increasing=True)).T   # rows: L_r coeffs
_LAGRANGE_T = None


def _lagrange_basis():
    global _LAGRANGE_T
    if _LAGRANGE_T is None:
        from flexjoint._polyexp import PolyExpBasis

        _LAGRANGE_T = PolyExpBasis(_LAGRANGE)
    return _LAGRANGE_T


def _filon_panels(knots, panels_per_segment):
    """Panel starts and widths ``(a, h)`` on each segment between ``knots``."""
    a_all, h_all = [], []
    for a, b in zip(knots[:-1], knots[1:], strict=True):
        if b - a <= 1e-12:
            continue
        e = np.linspace(a, b, panels_per_segment + 1)
        a_all.append(e[:-1])
        h_all.append(np.diff(e))
    return np.concatenate(a_all), np.concatenate(h_all)


def _filon_transform(values, a, h, omegas):
    """``∫ v(t) e^{−iω_k t} dt`` from ``values`` (panels, 8, n) at the GL nodes -> (k, n)."""
    basis = _lagrange_basis()
    beta = omegas[:, None] * h[None, :]                      # (k, P)
    L = basis(beta)                                           # (k, P, 8)
    phase = h[None, :] * np.exp(-1j * omegas[:, None] * a[None, :])
    return np.einsum("kp,kpr,prn->kn", phase, L, values)


def _rigid_rate(links, qs):
    """``τ̇_l = d/dt (M(q) q̈ + c(q, q̇) + g(q))`` along a path ``qs`` (5, m, n)."""
    tau_dot = getattr(links, "_tau_dot", None)
    if tau_dot is not None:                 # URDF: exact first derivative, no second one
        out = np.empty(qs.shape[1:])
        for k in range(qs.shape[1]):
            q, v, acc, j = (np.ascontiguousarray(qs[i, k]) for i in range(4))
            out[k] = tau_dot(q, v, acc, v, acc, j)
        return out
    return links.inverse_dynamics_derivatives(qs)[1]


def _segment_knots(t_end, *sources):
    knots = {0.0, float(t_end)}

    def add(b):
        if 0.0 < float(b) < t_end:
            knots.add(float(b))

    for src in sources:
        for b in getattr(src, "breakpoints", ()) or ():
            add(b)
        for tr in _trajectories(src) or ():
            add(tr.t_f)
            for b in getattr(tr, "breakpoints", ()) or ():
                add(b)
    return sorted(knots)


def _modes_batch(arm, q):
    """Held-motor ``ω`` (m, n) [rad/s] and M-orthonormal shapes (m, n, n) at poses ``q``."""
    M = np.asarray(arm.links.mass_matrix(q), dtype=float)
    G = np.asarray(arm.links.gravity_jacobian(q), dtype=float)
    S = np.diag(arm.K) + 0.5 * (G + np.swapaxes(G, -1, -2))
    L = np.linalg.cholesky(0.5 * (M + np.swapaxes(M, -1, -2)))
    Li = np.linalg.inv(L)
    A = Li @ S @ np.swapaxes(Li, -1, -2)
    w2, V = np.linalg.eigh(0.5 * (A + np.swapaxes(A, -1, -2)))
    Phi = np.swapaxes(Li, -1, -2) @ V
    if np.any(w2 <= 0.0):
        bad = int(np.flatnonzero(np.any(w2 <= 0.0, axis=-1))[0])
        raise InvalidParameterError(
            f"the pose {np.degrees(q[bad]).round(6).tolist()} deg on the plan is statically "
            "unstable with the motors held (K + dg/dq not positive definite)")
    return np.sqrt(w2), Phi


# ∫₀^{τ_r} L_s(τ) dτ for the Lagrange basis of the 8 Gauss nodes (cumulative phase in a panel)
_LAGRANGE_CUM = np.array([[np.polyval(np.polyint(c[::-1]), tau) for c in _LAGRANGE]
                          for tau in _GL_NODES])
_GL_WEIGHTS = 0.5 * np.polynomial.legendre.leggauss(8)[1]


def _modal_phasors(arm, model, link_plan, mref, ff, t_end, q_f, *, adiabatic: bool,
                   panels_per_segment: int = 40):
    """``(ω_f, Φ_f, C, Θ_T)``: goal modes, modal residual phasors and the end phase.

    After ``t_end`` the modal coordinates are ``η_k(t) = −Re(e^{i(Θ_T,k + ω_f,k (t − t_end))}
    C_k)``. ``C_k = ∫ ṗ_k √(ω_k/ω_f,k) e^{−iΘ_k} dt`` with ``ṗ_k = −φ_kᵀ ḟ / ω_k²``,
    ``Θ_k = ∫ ω_k`` (adiabatic: modes along the plan) or ``ω_f,k t`` (frozen at ``q_f``).
    """
    knots = _segment_knots(t_end, link_plan, mref)
    a, h = _filon_panels(knots, panels_per_segment)
    P = a.size
    t = (a[:, None] + h[:, None] * _GL_NODES[None, :]).ravel()
    n = arm.n_joints
    qs = np.asarray(link_plan.evaluate(t, 4), dtype=float)            # (5, m, n)
    th = _motor_command(model, mref, ff, t, 2)                          # (3, m, n)
    fdot = (_rigid_rate(arm.links, qs) + arm.D_l * qs[2] - arm.K * (th[1] - qs[1])
            - arm.D * (th[2] - qs[2]))                                  # (m, n)
    w_f, Phi_f = _modes_batch(arm, q_f[None, :])
    w_f, Phi_f = w_f[0], Phi_f[0]
    if adiabatic:
        W, PH = _modes_batch(arm, qs[0])                                # (m, k), (m, n, k)
        # continuity of the shapes along the plan, anchored at the goal's signs
        ref_shape = Phi_f
        for j in range(t.size - 1, -1, -1):
            sgn = np.sign(np.einsum("nk,nk->k", PH[j], ref_shape))
            sgn[sgn == 0.0] = 1.0
            PH[j] *= sgn
            ref_shape = PH[j]
    else:
        W = np.broadcast_to(w_f, (t.size, n))
        PH = np.broadcast_to(Phi_f, (t.size, n, n))
    pdot = -np.einsum("mnk,mn->mk", PH, fdot) / W**2 * np.sqrt(W / w_f)   # (m, k)
    Wp = W.reshape(P, 8, n)
    dtheta = h[:, None] * np.einsum("r,prk->pk", _GL_WEIGHTS, Wp)        # phase gained per panel
    theta_a = np.concatenate([np.zeros((1, n)), np.cumsum(dtheta, axis=0)[:-1]])
    wbar = dtheta / h[:, None]                                           # (P, k)
    theta_nodes = theta_a[:, None, :] + h[:, None, None] * np.einsum("rs,psk->prk",
                                                                     _LAGRANGE_CUM, Wp)
    slow = pdot.reshape(P, 8, n) * np.exp(
        -1j * (theta_nodes - theta_a[:, None, :]
               - wbar[:, None, :] * (h[:, None, None] * _GL_NODES[None, :, None])))
    basis = _lagrange_basis()
    Lr = basis(wbar * h[:, None])                                        # (P, k, 8)
    C = np.einsum("pk,pkr,prk->k", h[:, None] * np.exp(-1j * theta_a), Lr, slow)
    theta_T = theta_a[-1] + dtheta[-1]
    return w_f, Phi_f, C, theta_T


# --------------------------------------------------------- modal estimate in a motor PD loop
def _loop_gains(loop, model):
    """``(kp, kd)`` per joint [N·m/rad, N·m·s/rad] of a motor PD loop, or ``None``.

    ``loop``: ``None`` (ideal motor tracking), ``"pd-feedforward"`` (the gains of
    :meth:`MotorPDFeedforward.for_arm` on ``model``), a :class:`MotorPDFeedforward`, or a pair
    ``(kp, kd)``.
    """
    if loop is None:
        return None
    from flexjoint.control.pd_feedforward import MotorPDFeedforward

    if isinstance(loop, str):
        if loop != "pd-feedforward":
            raise InvalidParameterError(
                f"loop must be None (ideal motor tracking), 'pd-feedforward', a "
                f"MotorPDFeedforward or (kp, kd), got {loop!r}")
        loop = MotorPDFeedforward.for_arm(model)
    if isinstance(loop, MotorPDFeedforward):
        return np.asarray(loop.kp, dtype=float), np.asarray(loop.kd, dtype=float)
    try:
        kp, kd = (np.broadcast_to(np.asarray(v, dtype=float), (model.n_joints,)).copy()
                  for v in loop)
    except (TypeError, ValueError):
        raise InvalidParameterError(
            f"loop must be None, 'pd-feedforward', a MotorPDFeedforward or (kp, kd), got "
            f"{loop!r}") from None
    if not (np.all(np.isfinite(kp)) and np.all(np.isfinite(kd)) and np.all(kp > 0.0)
            and np.all(kd >= 0.0)):
        raise InvalidParameterError(
            f"loop gains must be finite with kp > 0 and kd >= 0, got kp={kp.tolist()}, "
            f"kd={kd.tolist()}")
    return kp, kd


def _loop_state_matrices(arm, q, kp, kd, *, links_cache=None):
    """State matrices of the linearised arm + motor PD loop at poses ``q`` (m, n).

    Coordinates ``y = (δ, ε)``, ``δ = q − q_d``, ``ε = θ − θ_d``; second order
    ``𝕄 ÿ + ℂ ẏ + 𝕂 y = F`` with ``𝕄 = diag(M, B)``, ``𝕂 = [[K + G, −K], [−K, K + K_p]]``,
    ``ℂ = [[D_l + D, −D], [−D, D + F_m + K_d]]``. Returns ``(A (m, 4n, 4n), Minv (m, 2n, 2n),
    Kmat (m, 2n, 2n))``. ``links_cache``: a dict reused across calls at the same poses
    ``q`` (``M`` and the symmetrised ``G`` per links object: arms that differ only in their
    joint stiffness share them).
    """
    m, n = q.shape
    key = id(arm.links)
    if links_cache is not None and key in links_cache:
        M, G = links_cache[key][1:]
    else:
        M = np.asarray(arm.links.mass_matrix(q), dtype=float)
        G = np.asarray(arm.links.gravity_jacobian(q), dtype=float)
        G = 0.5 * (G + np.swapaxes(G, -1, -2))
        if links_cache is not None:          # (the links object is kept: its id stays unique)
            links_cache[key] = (arm.links, M, G)
    K, D = np.diag(arm.K), np.diag(arm.D)
    mass = np.zeros((m, 2 * n, 2 * n))
    mass[:, :n, :n] = 0.5 * (M + np.swapaxes(M, -1, -2))
    mass[:, n:, n:] = np.diag(arm.B)
    stiff = np.zeros((m, 2 * n, 2 * n))
    stiff[:, :n, :n] = K + G
    stiff[:, :n, n:] = -K
    stiff[:, n:, :n] = -K
    stiff[:, n:, n:] = K + np.diag(kp)
    damp = np.zeros((2 * n, 2 * n))
    damp[:n, :n] = np.diag(arm.D_l) + D
    damp[:n, n:] = -D
    damp[n:, :n] = -D
    damp[n:, n:] = D + np.diag(arm.F_m + kd)
    Minv = np.linalg.inv(mass)
    A = np.zeros((m, 4 * n, 4 * n))
    A[:, :2 * n, 2 * n:] = np.eye(2 * n)
    A[:, 2 * n:, :2 * n] = -Minv @ stiff
    A[:, 2 * n:, 2 * n:] = -Minv @ damp
    return A, Minv, stiff


def _matched_modes(A):
    """Eigen-decompositions of ``A`` (m, N, N) along a path, matched and gauged.

    Mode ``k`` at node ``j`` is the one of node ``j + 1`` it overlaps most (assignment on
    ``|W_{j+1} V_j|``, walking back from the last node), and its right eigenvector is scaled
    so that ``w_k(t_{j+1}) · v_k(t_j) = 1`` (parallel transport: the adiabatic gauge term
    ``(W V̇)_kk`` vanishes to first order in the node spacing). Returns ``(lam (m, N),
    V (m, N, N), W (m, N, N))`` with ``W = V⁻¹``.
    """
    lam0, V0 = np.linalg.eig(A)
    lam, V, W = _match_batch(lam0[None], V0[None])
    return lam[0], V[0], W[0]


def _match_batch(lam0, V0):
    """:func:`_matched_modes` on ``G`` paths at once from their raw eigenpairs ``lam0``
    (G, m, N), ``V0`` (G, m, N, N): ``(lam, V, W)`` of the same shapes."""
    W0 = np.linalg.inv(V0)
    lam, P, c = _match_order(lam0, V0, W0)
    ci = 1.0 / c                      # (one complex division per mode, not per entry)
    if P is None:
        return lam, V0 * ci[:, :, None, :], W0 * c[:, :, :, None]
    V = np.take_along_axis(V0, P[:, :, None, :], axis=3) * ci[:, :, None, :]
    W = np.take_along_axis(W0, P[:, :, :, None], axis=2) * c[:, :, :, None]
    return lam, V, W


def _match_order(lam0, V0, W0):
    """The matching and gauge of :func:`_match_batch` without forming the matched matrices:
    ``(lam (G, m, N), P, c (G, m, N))``; mode ``k`` at node ``j`` is LAPACK's column
    ``P[g, j, k]`` (``P`` ``None``: the raw order at every node), with right eigenvector
    ``V0[:, P] / c`` and left eigenvector ``c W0[P, :]``."""
    from scipy.optimize import linear_sum_assignment

    g, m, N = lam0.shape
    # raw overlaps of consecutive nodes: ov[b, j, r, c] = w_r(j+1) · v_c(j)
    ov = W0[:, 1:] @ V0[:, :-1]                                # (G, m − 1, N, N)
    mag = np.abs(ov)
    loc = np.argmax(mag, axis=3)                               # raw col of j per raw row of j+1
    srt = np.sort(loc, axis=2)
    ambiguous = np.argwhere(np.any(srt[..., 1:] == srt[..., :-1], axis=2))
    for b, j in ambiguous:                # no clear winner per mode: optimal assignment
        rows, cols = linear_sum_assignment(-mag[b, j])
        loc[b, j] = cols[np.argsort(rows)]
    # mode k at node j is raw column P[b, j, k]; the last node defines the modes
    # (composed only at the nodes where some path's raw order changes: elsewhere
    # P[:, j] = P[:, j + 1])
    changed = np.flatnonzero(np.any(loc != np.arange(N), axis=(0, 2)))
    identity = changed.size == 0      # LAPACK's order is the modes' order at every node
    # gauge: v_k(j) = v0 / c_j[k] with w_k(j+1) · v_k(j) = 1  =>  c_j = c_{j+1} R_j
    if identity:
        P = None
        R = np.diagonal(ov, axis1=2, axis2=3)                             # (G, m − 1, N)
    else:
        P = np.empty((g, m, N), dtype=int)
        cur = np.broadcast_to(np.arange(N), (g, N))
        upper = m                         # P[:, j] = cur for j in [below, upper)
        for j in changed[::-1]:
            P[:, j + 1:upper] = cur[:, None, :]
            cur = np.take_along_axis(loc[:, j], cur, axis=1)
            upper = j + 1
        P[:, :upper] = cur[:, None, :]
        bi = np.arange(g)[:, None, None]
        R = ov[bi, np.arange(m - 1)[None, :, None], P[:, 1:], P[:, :-1]]
    c = np.ones((g, m, N), dtype=complex)
    c[:, :-1] = np.cumprod(R[:, ::-1], axis=1)[:, ::-1]
    lam = lam0 if P is None else np.take_along_axis(lam0, P, axis=2)
    return lam, P, c


def _loop_phasors(arm, model, link_plan, mref, ff, t_end, q_f, kp, kd, *, adiabatic: bool,
                  panels_per_segment: int = 40):
    """``(lam_f, V_f, c)``: goal-pose closed-loop eigenvalues, right eigenvectors and the
    amplitudes after ``t_end``: ``x(t) = Σ_k V_f[:, k] c_k e^{λ_k (t − t_end)}`` (real sum
    over all ``4n`` modes; the link deviation is rows ``0..n−1``).

    With ``z = W x`` and ``p_k = −(W_F F)_k / λ_k`` the quasi-static part, the oscillating
    part ``w_k = z_k − p_k`` obeys ``ẇ_k = λ_k w_k − ṗ_k`` (adiabatic: coupling between modes
    dropped, ``ṗ_k ≈ −(W_F Ḟ)_k / λ_k``), so ``c_k = e^{Θ_k(T)} w_k(0) − ∫₀^T
    e^{Θ_k(T) − Θ_k(s)} ṗ_k(s) ds``, ``Θ_k = ∫ λ_k``. ``w(0)`` is the start's departure
    from the loop's quasi-static state (non-zero when the true stiffness differs from the
    model's: the feed-forward then does not hold the start pose exactly).
    """
    if adiabatic:
        return _loop_phasors_batch([arm], model, [(link_plan, mref, ff, t_end, q_f)], kp, kd,
                                   panels_per_segment=panels_per_segment)[0][0]
    n = arm.n_joints
    t, a, h, qs, th = _loop_nodes(model, link_plan, mref, ff, t_end, panels_per_segment)
    Fdot = _loop_forcing_rate(arm, model, qs, th, _rigid_rate(arm.links, qs))
    A, Minv, stiff = _loop_state_matrices(arm, np.repeat(q_f[None, :], 2, axis=0), kp, kd)
    lam1, V1 = np.linalg.eig(A[-1])
    W1 = np.linalg.inv(V1)
    m = t.size
    WMF = _motor_projection(np.broadcast_to(W1[:, 2 * n:], (1, m, 4 * n, 2 * n)),
                            np.broadcast_to(Minv[-1], (1, m, 2 * n, 2 * n)), Fdot[None])[0]
    lam = np.broadcast_to(lam1, (t.size, 4 * n))
    c = _loop_amplitudes([arm], model, [(link_plan, mref, ff)], lam[None], WMF[None],
                         W1[None], stiff[-1][None], qs[0, :1][None], h[None])[0]
    return lam1, V1, c


def _loop_nodes(model, link_plan, mref, ff, t_end, panels_per_segment):
    """The Filon/Gauss nodes of a plan: ``(t (m,), a (P,), h (P,), qs (5, m, n), th (3, m,
    n))`` (link plan and motor command with derivatives at the nodes)."""
    knots = _segment_knots(t_end, link_plan, mref)
    a, h = _filon_panels(knots, panels_per_segment)
    t = (a[:, None] + h[:, None] * _GL_NODES[None, :]).ravel()
    qs = np.asarray(link_plan.evaluate(t, 4), dtype=float)             # (5, m, n)
    th = _motor_command(model, mref, ff, t, 2)                           # (3, m, n)
    return t, a, h, qs, th


def _loop_forcing_rate(arm, model, qs, th, rigid_rate):
    """``Ḟ = (−ḟ, ḣ)`` (m, 2n) at the nodes of a plan on the true ``arm``."""
    fdot = (rigid_rate + arm.D_l * qs[2] - arm.K * (th[1] - qs[1])
            - arm.D * (th[2] - qs[2]))
    hdot = (model.K - arm.K) * (th[1] - qs[1]) + (model.F_m - arm.F_m) * th[2] \
        + (model.D - arm.D) * (th[2] - qs[2])
    return np.concatenate([-fdot, hdot], axis=-1)


def _loop_phasors_batch(arms, model, items, kp, kd, *, panels_per_segment: int = 40):
    """Adiabatic :func:`_loop_phasors` of every plan of ``items`` (``(link_plan, mref, ff,
    t_end, q_f)`` each) on every arm of ``arms``, evaluated as stacked arrays, in chunks of
    plans whose stacked matrices hold at most ``_BATCH_ENTRIES`` complex entries: per chunk
    the state matrices along the plans' nodes in one call per arm (``M``, ``∂g/∂q`` once per
    links object), one batched eigen-decomposition and inverse, the mode matching
    (:func:`_match_order`: only eigenvalue vectors, the left eigenvectors' motor half, the
    first node's left and the goal's right eigenvectors are formed) and the phasor
    quadrature batched over the (plan, arm) pairs with the same number of nodes. Returns
    ``out[plan][arm] = (lam_f, V_f, c)``.
    """
    nodes = [_loop_nodes(model, lp, mr, ff, te, panels_per_segment)
             for lp, mr, ff, te, _qf in items]
    # in chunks of plans whose stacked state matrices stay within _BATCH_ENTRIES complex
    # entries (~32 MB an array): the same arithmetic per matrix, temporaries that fit in memory
    width = (4 * (arms[0].n_joints if arms else 1)) ** 2 * max(len(arms), 1)
    out, chunk, count = [], [], 0
    for item, nd in zip(items, nodes, strict=True):
        size = (nd[0].size + 1) * width
        if chunk and count + size > _BATCH_ENTRIES:
            out += _loop_phasors_chunk(arms, model, *zip(*chunk, strict=True), kp, kd)
            chunk, count = [], 0
        chunk.append((item, nd))
        count += size
    if chunk:
        out += _loop_phasors_chunk(arms, model, *zip(*chunk, strict=True), kp, kd)
    return out


#: complex entries of the stacked state matrices evaluated at once by _loop_phasors_batch
_BATCH_ENTRIES = 2 ** 21


def _loop_phasors_chunk(arms, model, items, nodes, kp, kd):
    """:func:`_loop_phasors_batch` on ``items`` with their :func:`_loop_nodes` ``nodes``."""
    sizes = [nd[0].size + 1 for nd in nodes]                      # nodes + the goal pose
    poses = np.concatenate([np.concatenate([nd[3][0], it[4][None, :]])
                            for nd, it in zip(nodes, items, strict=True)])
    starts = np.concatenate([[0], np.cumsum(sizes)])
    rates: dict[int, list] = {}
    mats = []
    links_cache: dict[int, tuple] = {}
    for arm in arms:
        key = id(arm.links)
        if key not in rates:            # the rigid rate depends on the links only
            rates[key] = [_rigid_rate(arm.links, nd[3]) for nd in nodes]
        mats.append(_loop_state_matrices(arm, poses, kp, kd, links_cache=links_cache))
    A_all = np.stack([m[0] for m in mats])                        # (arms, Σ sizes, N, N)
    lam_all, V_all = np.linalg.eig(A_all)
    W_all = np.linalg.inv(V_all)
    n2 = mats[0][1].shape[-1]
    out = [[None] * len(arms) for _ in items]
    groups: dict[int, list[tuple[int, int]]] = {}
    for p, size in enumerate(sizes):
        for r in range(len(arms)):
            groups.setdefault(size, []).append((p, r))
    for size, pairs in groups.items():
        if len(groups) == 1:          # every plan has the same nodes: reshapes, no copies
            pairs = [(p, r) for r in range(len(arms)) for p in range(len(items))]
            g = len(pairs)

            def part(x, g=g, size=size):
                return x.reshape(g, size, *x.shape[2:])
        else:
            sl = [slice(starts[p], starts[p] + size) for p, _ in pairs]

            def part(x, pairs=pairs, sl=sl):
                return np.stack([x[r, s] for (_, r), s in zip(pairs, sl, strict=True)])
        lam0, V0, W0 = part(lam_all), part(V_all), part(W_all)
        Minv = part(np.stack([m[1] for m in mats]))
        stiff0 = np.stack([mats[r][2][starts[p]] for p, r in pairs])
        lam, P, c = _match_order(lam0, V0, W0)
        Fdot = np.stack([_loop_forcing_rate(arms[r], model, nodes[p][3], nodes[p][4],
                                            rates[id(arms[r].links)][p]) for p, r in pairs])
        # the matched left eigenvectors' motor half c W0[P, 2n:] at the plan's nodes (the
        # right eigenvectors only at the goal, W in full only at the start)
        Wh = W0[:, :-1, :, n2:]
        W_first = W0[:, 0]
        V_last = V0[:, -1]
        if P is not None:
            Wh = np.take_along_axis(Wh, P[:, :-1, :, None], axis=2)
            W_first = np.take_along_axis(W_first, P[:, 0, :, None], axis=1)
            V_last = np.take_along_axis(V_last, P[:, -1, None, :], axis=2)
        WMF = _motor_projection(Wh * c[:, :-1, :, None], Minv[:, :-1], Fdot)
        q_start = np.stack([nodes[p][3][0, :1] for p, _ in pairs])
        h = np.stack([nodes[p][2] for p, _ in pairs])
        c = _loop_amplitudes([arms[r] for _, r in pairs], model,
                             [items[p][:3] for p, _ in pairs], lam[:, :-1], WMF,
                             W_first * c[:, 0, :, None], stiff0, q_start, h)
        for g, (p, r) in enumerate(pairs):
            out[p][r] = (lam[g, -1], V_last[g], c[g])
    return out


def _motor_projection(Wh, Minv, Fdot):
    """``W[:, 2n:] M⁻¹ Ḟ`` (G, m, N) from the left eigenvectors' motor half ``Wh`` (G, m, N,
    2n), ``Minv`` (G, m, 2n, 2n) and ``Ḟ`` (G, m, 2n) (``(W M⁻¹) Ḟ`` in that order)."""
    WF = np.einsum("gmkj,gmji->gmki", Wh, Minv)                         # (G, m, N, 2n)
    return np.einsum("gmki,gmi->gmk", WF, Fdot)


def _loop_amplitudes(arms, model, plans, lam, WMF, W_first, stiff_first, q_start, h):
    """The amplitudes ``c`` (G, N) of :func:`_loop_phasors` for ``G`` (plan, arm) pairs of
    equal node count: ``arms`` and ``plans`` (``(link_plan, mref, ff)`` each) per pair,
    ``lam`` (G, m, N) the matched eigenvalues at the plan's ``m`` nodes, ``WMF`` (G, m, N)
    their left eigenvectors' ``W[:, 2n:] M⁻¹ Ḟ`` there, ``W_first`` (G, N, N) and
    ``stiff_first`` (G, 2n, 2n) the left eigenvectors and ``𝕂`` at the first node,
    ``q_start`` (G, 1, n), ``h`` (G, P) panel widths."""
    g = lam.shape[0]
    n2 = stiff_first.shape[-1]
    pdot = -WMF / lam                                                    # (G, m, N)
    P = h.shape[1]
    # phase Θ_k: Gauss-Legendre per panel, cumulative at the panel starts
    L8 = lam.reshape(g, P, 8, -1)
    dth = h[:, :, None] * np.einsum("r,gprk->gpk", _GL_WEIGHTS, L8)      # (G, P, N)
    th_a = np.concatenate([np.zeros((g, 1, dth.shape[2])),
                           np.cumsum(dth, axis=1)[:, :-1]], axis=1)
    th_T = th_a[:, -1] + dth[:, -1]
    lbar = dth / h[:, :, None]
    th_nodes = th_a[:, :, None, :] + h[:, :, None, None] * np.einsum(
        "rs,gpsk->gprk", _LAGRANGE_CUM, L8)
    slow = pdot.reshape(g, P, 8, -1) * np.exp(
        -(th_nodes - th_a[:, :, None, :] - lbar[:, :, None, :] * (
            h[:, :, None, None] * _GL_NODES[None, None, :, None])))
    Lr = _lagrange_basis()(-1j * lbar * h[:, :, None])                    # (G, P, N, 8)
    c = -np.einsum("gpk,gpkr,gprk->gk", h[:, :, None] * np.exp(th_T[:, None, :] - th_a), Lr,
                   slow)
    # the start's departure from the quasi-static state (linear model at the start pose)
    n = n2 // 2
    for b in range(g):
        a_, (lp, mr, f_) = arms[b], plans[b]
        F0 = _static_forcing(a_, model, lp, mr, f_)
        G0 = np.asarray(a_.links.gravity_jacobian(q_start[b]), dtype=float)[0]
        y_start = np.zeros(2 * n2)
        y_start[:n] = np.linalg.solve(np.diag(a_.K) + 0.5 * (G0 + G0.T), F0[:n])
        y_qs = np.zeros(2 * n2)
        y_qs[:n2] = np.linalg.solve(np.asarray(stiff_first[b]), F0)
        c[b] = c[b] + np.exp(th_T[b]) * (W_first[b] @ (y_start - y_qs))
    return c


def _static_forcing(arm, model, link_plan, mref, ff) -> np.ndarray:
    """``F = (−f, h)`` at rest at the plan's start: ``f = g(q_d) − K(θ_d − q_d)`` on the links,
    ``h = (K̂ − K)(θ_d − q_d)`` (the feed-forward's stiffness error) on the motors."""
    q = np.asarray(link_plan.evaluate(np.zeros(()), 0)[0], dtype=float)
    th = _motor_command(model, mref, ff, np.zeros(()), 0)[0]
    f = np.asarray(arm.links.gravity(q), dtype=float) - arm.K * (th - q)
    return np.concatenate([-f, (model.K - arm.K) * (th - q)])


def _window_grid(t0, settle, f_max):
    n = int(min(200_000, max(2000, math.ceil(settle * f_max * 40))))
    return np.linspace(t0, t0 + settle, n)


#: ``modes=`` of :func:`modal_residual`
MODAL_MODELS = ("adiabatic", "frozen", "linear")


def modal_residual(arm, plan, *, pose=None, model=None, method: str = "window",
                   modes: str = "adiabatic", settle: float = 1.5,
                   panels_per_segment: int = 40, loop=None) -> ArmResidual:
    """Fast modal estimate of the residual vibration of ``plan`` on ``arm``.

    Parameters
    ----------
    arm : ElasticJointArm
        The (true) arm whose held-motor modes carry the vibration.
    plan : ArmPlan
        The plan; its motor reference (with ``plan.feedforward``) is what the motors follow.
    pose : array_like (n,), optional
        Pose of the residual modes [rad] (default: the plan's goal).
    model : ElasticJointArm, optional
        The model the motor reference was computed with (default: the reference's ``arm``
        if it has one, else ``arm``): the static term ``K⁻¹ g`` of ``feedforward="static"``.
    method : {"window", "bound"}
        ``"window"``: half the peak-to-peak of the superposed modal response over
        ``[duration_s, duration_s + settle]`` (comparable with :func:`simulated_residual`);
        ``"bound"``: ``Σ_k |Φ_ik||C_k|`` (an upper bound, independent of the window).
    modes : {"adiabatic", "frozen", "linear"}
        The motion model of the deviation ``e = q − q_d`` from the plan,
        ``M(q_d) ë + (K + G(q_d)) e = −f``, ``f = τ_l(q_d, q̇_d, q̈_d) − K(θ_d − q_d)``:

        * ``"adiabatic"`` (default): the exact forcing rate ``ḟ`` drives the held-motor modes
          *along the plan* (``ω_k(t)``, ``φ_k(t)``), with the WKB phase ``Θ_k = ∫ ω_k dt``
          and amplitude factor ``√(ω_k/ω_f)``; the residual modes are those at ``pose``.
          Within 1.5 % of the simulation on planar2 up to 60° per joint.
        * ``"frozen"``: the same forcing with the modes frozen at ``pose``. The phase error
          ``∫(ω_k(t) − ω_f) dt`` makes it off by up to ~50 % on well-tuned plans (where the
          residual is a fine cancellation).
        * ``"linear"``: everything linearised at ``pose`` (closed form for polynomial plans,
          ``C_k = ω_k⁻² φ_kᵀ K ∫ θ̇_d e^{−iω_k t} dt``); as inaccurate as ``"frozen"``.

        ``"adiabatic"``/``"frozen"`` need the link plan's derivatives up to order 4.
    settle : float
        Window length [s] for ``"window"``.
    panels_per_segment : int
        Filon panels (8 Gauss nodes each) per smooth segment of the plan.
    loop : None, "pd-feedforward", MotorPDFeedforward or (kp, kd)
        ``None`` (default): the motors follow ``θ_d`` exactly (held-motor modes). A motor PD
        loop (the ``pd-feedforward`` controller, gains on ``model``): the estimate then
        follows the linearised arm *and* motors in that loop, ``𝕄 ÿ + ℂ ẏ + 𝕂 y = F`` in
        ``y = (q − q_d, θ − θ_d)`` with ``𝕄 = diag(M, B)``, ``𝕂 = [[K + G, −K], [−K, K +
        K_p]]``, ``ℂ = diag(D_l, F_m + K_d)`` (+ ``D`` between them), forced by the plan's
        link force ``−f`` and the feed-forward's stiffness error ``(K̂ − K)(θ_d − q_d)``:
        its ``4n`` complex modes along the plan (adiabatic, matched node to node), their
        damping included. ``modes="linear"`` is not available with a loop.

    Returns
    -------
    ArmResidual
        ``info``: ``modal_phasors`` (complex ``C_k``), ``contributions`` (complex ``A_ik``
        with ``q_i − goal_i = Re Σ_k A_ik e^{iω_k t}`` after the move, joint × mode: the
        convention of ``simulated_residual(..., fit_modes=True)``), ``pose``, ``modes``.

    Examples
    --------
    >>> import numpy as np
    >>> import flexjoint as fj
    >>> arm = fj.ElasticJointArm.from_robot("planar2")
    >>> move = fj.ArmMove(arm, np.radians([0, 0]), np.radians([60, -30]), t_f=1.5)
    >>> est = fj.modal_residual(arm, fj.plan_quintic(move))         # ideal motor tracking
    >>> est.method, est.frequencies_hz.round(2).tolist()              # modes at the goal [Hz]
    ('modal-window', [2.61, 10.99])
    >>> f"{est.residual_rad * 1e3:.2f} mrad"
    '0.45 mrad'
    """
    _check_arm(arm)
    if method not in RESIDUAL_METHODS:
        raise InvalidParameterError(
            f"method must be one of {', '.join(RESIDUAL_METHODS)}, got {method!r}")
    if modes not in MODAL_MODELS:
        raise InvalidParameterError(
            f"modes must be one of {', '.join(MODAL_MODELS)}, got {modes!r}")
    link_plan, mref, ff, dur = _plan_parts(plan)
    if model is None:
        model = getattr(mref, "arm", None)
        if model is None or not hasattr(model, "links"):
            model = arm
    q_f = _pose(arm, np.asarray(link_plan.end, dtype=float) if pose is None else pose, "pose")
    held = held_motor_modes(arm, q_f)
    if not held.stable:
        raise InvalidParameterError(
            f"the pose {np.degrees(q_f).round(6).tolist()} deg is statically unstable with the "
            "motors held (K + dg/dq not positive definite); no residual vibration modes")
    t_end = max(dur, float(link_plan.t_f))
    gains = _loop_gains(loop, model)
    if gains is not None and modes == "linear":
        raise InvalidParameterError(
            "modes='linear' has no motor-loop form; use modes='adiabatic' (default) or "
            "'frozen' with loop=")
    if modes != "linear" and getattr(link_plan, "max_order", 4) < 4:
        raise InvalidParameterError(
            f"modes={modes!r} needs the link plan's derivatives up to order 4, the plan gives "
            f"{link_plan.max_order}; use modes='linear' or a smoother plan")
    if gains is not None:
        return _loop_residual(arm, model, link_plan, mref, ff, t_end, dur, q_f, gains, method,
                              modes, settle, panels_per_segment)
    if modes == "linear":
        w = np.sqrt(held.omega_squared)
        Phi = held.shapes
        F = motor_rate_transform(model, mref, ff, w, pose=q_f, t_end=t_end)   # (k, n)
        C = np.einsum("jk,j,kj->k", Phi, arm.K, F) / w**2
        theta_T = w * t_end
    else:
        w, Phi, C, theta_T = _modal_phasors(arm, model, link_plan, mref, ff, t_end, q_f,
                                            adiabatic=modes == "adiabatic",
                                            panels_per_segment=panels_per_segment)
    contrib = np.abs(Phi) * np.abs(C)[None, :]                          # (joint i, mode k)
    if method == "bound":
        amp = contrib.sum(axis=1)
        window = (dur, float("inf"))
        label = "modal-bound"
    else:
        settle = check_positive("settle", settle, unit="s")
        big = contrib.max(axis=0) >= 1e-6 * max(contrib.max(), 1e-300)
        fmax = float(np.max(w[big])) / (2 * np.pi) if np.any(big) else 1.0
        t = _window_grid(dur, settle, fmax)
        sig = -np.real(np.exp(1j * (theta_T[None, :] + (t[:, None] - t_end) * w[None, :]))
                       * C[None, :])                                    # (m, k)
        dq = sig @ Phi.T                                                 # (m, n)
        amp = _half_p2p(dq)
        window = (dur, dur + settle)
        label = "modal-window"
    return ArmResidual(residual_rad=float(amp.max()), per_joint_rad=amp, method=label,
                       window_s=window, frequencies_hz=w / (2.0 * np.pi),
                       modal_amplitudes_rad=np.abs(C), success=True, message="ok",
                       info={"pose": q_f.tolist(), "modal_phasors": C, "modes": modes,
                             "contributions": -Phi * (C * np.exp(1j * (theta_T - w * t_end)))[
                                 None, :],
                             "model": model.name, "arm": arm.name})


def modal_bounds(arms, plans, *, model=None, modes: str = "adiabatic", settle: float = 1.5,
                 panels_per_segment: int = 40, loop=None, contributions: bool = False):
    """:func:`modal_residual` with ``method="bound"`` for every plan on every arm, batched.

    Equal to ``modal_residual(arm, plan, model=model, method="bound", ...)`` for each pair
    (the same arithmetic, bit for bit; the adiabatic estimate in a motor loop, the swarm
    planners' cost, runs as stacked arrays: batched eigen-decompositions of the state matrices
    along the plans' nodes on all the arms, in chunks of plans of at most
    ``_BATCH_ENTRIES`` complex matrix entries, the mode matching and the phasor quadrature
    batched over the pairs; arms that share their links, e.g. stiffness-scaled ones, share
    ``M`` and ``∂g/∂q``). Other settings evaluate pair by pair.

    Parameters
    ----------
    arms : sequence of ElasticJointArm
        The (true) arms, e.g. the band's :func:`perturbed_arm` scenarios.
    plans : sequence of ArmPlan
        The plans (e.g. one swarm's candidates) on the nominal ``model``.
    model, modes, settle, panels_per_segment, loop
        As in :func:`modal_residual` (``model`` required when the plans' references carry no
        arm).
    contributions : bool
        Also return the pairs' ``info["contributions"]`` (complex, joint × mode).

    Returns
    -------
    ndarray (len(plans), len(arms))
        The bounds [rad]; with ``contributions=True`` ``(bounds, [[A, ...], ...])``.
    """
    arms = [_check_arm(a) for a in arms]
    plans = list(plans)
    out = np.empty((len(plans), len(arms)))
    contrib = [[None] * len(arms) for _ in plans]
    if not plans or not arms:
        return (out, contrib) if contributions else out
    parts = [_plan_parts(p) for p in plans]
    models = []
    for _lp, mref, _ff, _dur in parts:
        m = model
        if m is None:
            m = getattr(mref, "arm", None)
            if m is None or not hasattr(m, "links"):
                m = arms[0]
        models.append(m)
    gains = _loop_gains(loop, models[0])
    batch = (gains is not None and modes == "adiabatic"
             and all(m is models[0] for m in models)
             and all(getattr(lp, "max_order", 4) >= 4 for lp, *_ in parts))
    if not batch:
        for i, plan in enumerate(plans):
            for r, a in enumerate(arms):
                est = modal_residual(a, plan, model=models[i], method="bound", modes=modes,
                                     settle=settle, panels_per_segment=panels_per_segment,
                                     loop=loop)
                out[i, r] = est.residual_rad
                contrib[i][r] = est.info["contributions"]
        return (out, contrib) if contributions else out
    mdl = models[0]
    items = []
    checked = set()
    for lp, mref, ff, dur in parts:
        q_f = _pose(arms[0], np.asarray(lp.end, dtype=float), "pose")
        for r, a in enumerate(arms):
            if (r, q_f.tobytes()) in checked:
                continue
            checked.add((r, q_f.tobytes()))
            if not held_motor_modes(a, q_f).stable:
                raise InvalidParameterError(
                    f"the pose {np.degrees(q_f).round(6).tolist()} deg is statically unstable "
                    "with the motors held (K + dg/dq not positive definite); no residual "
                    "vibration modes")
        items.append((lp, mref, ff, max(dur, float(lp.t_f)), q_f))
    res = _loop_phasors_batch(arms, mdl, items, *gains, panels_per_segment=panels_per_segment)
    for i, (_lp, _mref, _ff, t_end, q_f) in enumerate(items):
        for r, a in enumerate(arms):
            s = _loop_summary(a, mdl, *res[i][r], t_end, parts[i][3], q_f, "bound", modes,
                              settle)
            out[i, r] = s.residual_rad
            contrib[i][r] = s.info["contributions"]
    return (out, contrib) if contributions else out


def _loop_residual(arm, model, link_plan, mref, ff, t_end, dur, q_f, gains, method, modes,
                   settle, panels_per_segment) -> ArmResidual:
    """:func:`modal_residual` in a motor PD loop (``loop=``)."""
    lam, V, c = _loop_phasors(arm, model, link_plan, mref, ff, t_end, q_f, *gains,
                              adiabatic=modes == "adiabatic",
                              panels_per_segment=panels_per_segment)
    return _loop_summary(arm, model, lam, V, c, t_end, dur, q_f, method, modes, settle)


def _loop_summary(arm, model, lam, V, c, t_end, dur, q_f, method, modes,
                  settle) -> ArmResidual:
    """The :class:`ArmResidual` of the loop's phasors ``(lam, V, c)`` (:func:`_loop_phasors`)."""
    n = arm.n_joints
    link = V[:n, :] * c[None, :]                                        # (joint, mode)
    upper = lam.imag >= 0.0
    # a complex pair oscillates with twice one member's amplitude; a real mode once
    contrib = np.where((lam[upper].imag > 0.0)[None, :], 2.0, 1.0) * link[:, upper]
    if method == "bound":
        amp = np.abs(contrib).sum(axis=1)
        window = (dur, float("inf"))
        label = "modal-bound"
    else:
        settle = check_positive("settle", settle, unit="s")
        mag = np.abs(contrib).max(axis=0)
        big = mag >= 1e-6 * max(mag.max(), 1e-300)
        w_up = np.abs(lam[upper].imag)
        fmax = float(np.max(w_up[big])) / (2 * np.pi) if np.any(big) else 1.0
        t = _window_grid(dur, settle, max(fmax, 1.0))
        dq = np.real(np.exp(np.outer(t - t_end, lam[upper])) @ contrib.T)  # (m, n)
        amp = _half_p2p(dq)
        window = (dur, dur + settle)
        label = "modal-window"
    osc = lam[upper]
    order = np.argsort(np.abs(osc.imag))
    return ArmResidual(residual_rad=float(amp.max()), per_joint_rad=amp, method=label,
                       window_s=window, frequencies_hz=np.abs(osc.imag)[order] / (2 * np.pi),
                       modal_amplitudes_rad=np.abs(contrib).max(axis=0)[order], success=True,
                       message="ok",
                       info={"pose": q_f.tolist(), "modes": modes, "loop": "motor-pd",
                             "eigenvalues": osc[order],
                             "damping_ratios": (-osc.real / np.abs(osc))[order],
                             "contributions": contrib[:, order] * np.exp(
                                 -1j * osc.imag[order] * t_end)[None, :],
                             "model": model.name, "arm": arm.name})
