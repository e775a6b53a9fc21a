"""Planners of vibration-free arm moves (issue 12): quintic, multi-mode shaping, time-varying
shaping, flatness, and the minimum duration of any planner under torque limits.

Every planner is ``f(move: ArmMove, **options) -> ArmPlan`` (see
:mod:`flexjoint.optimize.arm_problem`); :data:`PLANNERS` maps the names used by
``flexjoint arm compare`` to them (``hotp-pso`` and ``robust-minmax`` live in
:mod:`flexjoint.optimize.arm_pso` and are imported when called).

* ``quintic`` -- the quintic ``10τ³ − 15τ⁴ + 6τ⁵`` per joint over ``move.t_f``, motors on the
  static reference ``θ_d = q_d + K⁻¹ g(q_d)`` (eq. 18 per joint). The baseline.
* ``zvd-multimode`` (``ei-multimode``) -- the quintic convolved with the product
  ``S(s) = Π_k S_k(s)`` of one ZVD (EI) shaper per held-motor mode ``k`` of the goal pose
  (:func:`flexjoint.analysis.modes.held_motor_modes`); the *same* convolved shaper is applied to
  every joint. Linearised about the goal, the forcing of mode ``k`` is ``φ_kᵀ (K + G) q_d(t)``,
  whose transform carries the factor ``S(iω_k) = 0``: every mode of the linearisation is
  cancelled (EI: reduced to ``vtol`` with zero slope). By default the quintic is shortened so
  that the shaped plan ends at ``move.t_f`` (the same duration as the quintic).
* ``time-varying-shaping`` -- the same multi-mode ZVD train, but the impulse *delays* follow
  the modes along the path (after Thomsen, Kjær-Rasmussen, Jørgensen & Fahrenholtz, "Smooth
  online time-varying input shaping with fractional delay FIR filtering", Control Eng.
  Practice 2019, applied to Universal Robots arms): ``r_s(t) = Σ_j A_j r(t − τ_j(t))`` with
  ``τ_j(t) = Σ_k i_{jk} h_k(t)``, ``h_k(t) = π / (ω_k(q_p(t)) √(1 − ζ_k²))`` the damped half
  period of held-motor mode ``k`` at the scheduling pose ``q_p(t)``, ``i_{jk} ∈ {0, 1, 2}`` the
  ZVD impulse index of mode ``k`` in the convolved train and ``A_j`` the goal-pose amplitudes
  (constant; exactly constant for ``D = 0``). The scheduling pose (``schedule="shaped"``,
  default) is the goal-pose-shaped plan at time ``t`` -- close to where the arm actually is,
  as Thomsen et al. schedule on the robot's current configuration; ``schedule="base"`` uses the
  unshaped quintic (measured worse: planar2, 20° move, 2.5e-5 vs 1.6e-6 rad). ``h_k`` is a
  clamped cubic spline through 60 poses, so ``r_s`` has continuous first and second
  derivatives (``ṙ_s = Σ A_j ṙ(t − τ_j)(1 − τ̇_j)``, ``r̈_s`` likewise); after the scheduling
  plan ends the delays are the goal-pose ones (the plan ends like ``zvd-multimode``). Modes are
  followed by their rank (no crossing along the path is assumed).
* ``flatness`` -- the degree-9 ``flat9`` plan with the exact feed-forward motor reference
  (:class:`~flexjoint.trajectories.arm_feedforward.ArmMotorReference` ``"exact"``): zero
  residual on the nominal model (needs ``D = 0``).

:func:`minimum_duration` finds the shortest duration of a planner whose plan, checked by
simulation (:func:`flexjoint.analysis.arm_vibration.simulated_residual`), leaves at most
``residual_max`` and stays under the per-joint torque limits.

Angles in radians, times in seconds, torques in N·m.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flexjoint.errors import InvalidParameterError, check_array, check_positive
from flexjoint.optimize.arm_problem import ArmMove, ArmPlan, _static_reference, plan_quintic

__all__ = ["PLANNERS", "plan_quintic", "plan_multimode_shaped", "plan_zvd_multimode",
           "plan_ei_multimode", "plan_time_varying_shaping", "plan_flatness",
           "multimode_shaper", "goal_modes", "TimeVaryingShapedPlan", "minimum_duration",
           "MinimumDuration", "default_torque_limit", "get_planner"]

#: shortest base (unshaped) motion a shaped planner accepts [s]
_MIN_BASE_S = 0.05


# ----------------------------------------------------------------------------- modes, shapers
def goal_modes(arm, q) -> tuple[np.ndarray, np.ndarray]:
    """Held-motor natural frequencies ``ω_k`` [rad/s] and modal damping ratios at pose ``q``.

    ``ζ_k = φ_kᵀ (D + D_l) φ_k / (2 ω_k)`` with the M-orthonormal mode shapes ``φ_k`` (the joint
    and link damping act on the link with the motors held); 0 for the shipped robots.

    Raises
    ------
    InvalidParameterError
        If the pose is not a stable equilibrium with the motors held (``K + ∂g/∂q`` not
        positive definite): no oscillation to shape.
    """
    from flexjoint.analysis.modes import held_motor_modes

    m = held_motor_modes(arm, q)
    if not m.stable:
        raise InvalidParameterError(
            f"the pose {np.degrees(m.q).round(3).tolist()} deg of {arm.name} is not a stable "
            "equilibrium with the motors held (K + dg/dq is not positive definite); there are "
            "no modes to shape; choose another goal or stiffer joints")
    omega = np.sqrt(m.omega_squared)
    damp = np.diag(np.asarray(arm.D, dtype=float) + np.asarray(arm.D_l, dtype=float))
    zeta = np.einsum("ik,ij,jk->k", m.shapes, damp, m.shapes) / (2.0 * omega)
    if np.any(zeta >= 0.4):
        raise InvalidParameterError(
            f"modal damping ratios {zeta.round(3).tolist()} at the goal: shapers are designed "
            "for zeta < 0.4; reduce the joint damping D")
    return omega, zeta


#: a mode is shaped when the unshaped quintic of the move's duration leaves at least this
#: fraction of a step's residual at its frequency (``|F_quintic(ω_k)|``); the others are
#: already negligible (UR5: the wrist modes above ~100 Hz) and would only multiply impulses
SKIP_BELOW = 1e-6


def shaped_modes(arm, q, t_f: float, *, skip_below: float = SKIP_BELOW):
    """``(omega, zeta, skipped_hz)``: the held-motor modes at ``q`` worth shaping.

    Mode ``k`` is kept when ``|F_quintic(ω_k)| >= skip_below`` (the exact residual transform of
    the quintic over ``t_f``); the lowest mode is always kept.
    """
    omega, zeta = goal_modes(arm, q)
    keep = _mode_mask(omega, t_f, skip_below)
    return omega[keep], zeta[keep], (omega[~keep] / (2 * math.pi)).tolist()


def _mode_mask(omega, t_f, skip_below):
    from flexjoint.trajectories.polynomial import HOTP
    from flexjoint.trajectories.shaping import base_transform

    base = HOTP(0.0, float(t_f), 0.0, 1.0)
    mag = np.array([abs(complex(base_transform(base, float(w)))) for w in omega])
    keep = mag >= skip_below
    keep[0] = True
    return keep


def _convolve(shapers, name: str):
    """The impulse train of the product of ``shapers`` (times merged within 1e-12 s)."""
    from flexjoint.trajectories.shaping import Shaper

    amps = np.array([1.0])
    times = np.array([0.0])
    for s in shapers:
        amps = np.outer(amps, s.amplitudes).ravel()
        times = np.add.outer(times, s.times).ravel()
    order = np.argsort(times, kind="stable")
    amps, times = amps[order], times[order]
    out_a: list[float] = []
    out_t: list[float] = []
    for a, t in zip(amps, times, strict=True):
        if out_t and abs(t - out_t[-1]) <= 1e-12:
            out_a[-1] += float(a)
        else:
            out_a.append(float(a))
            out_t.append(float(t))
    total = sum(out_a)
    first = shapers[0]
    return Shaper(name, tuple(a / total for a in out_a), tuple(out_t), first.omega, first.zeta,
                  first.vtol)


def multimode_shaper(arm, q, kind: str = "zvd", *, vtol: float = 0.05, t_f=None,
                     skip_below: float = SKIP_BELOW):
    """One shaper cancelling every held-motor mode of ``arm`` at pose ``q``.

    The convolution (product of transforms) of one ``kind`` shaper (``"zv"``, ``"zvd"``,
    ``"ei"``) per mode; its transform vanishes (EI: is ``vtol``) at every mode frequency.
    With ``t_f`` given, only the modes of :func:`shaped_modes` (those a quintic over ``t_f``
    does not already suppress below ``skip_below``) are shaped.

    Returns
    -------
    (Shaper, list of Shaper)
        The convolved train (its ``omega``/``zeta`` are the lowest mode's) and the per-mode
        shapers.
    """
    from flexjoint.trajectories.shaping import ei_shaper, zv_shaper, zvd_shaper

    makers = {"zv": zv_shaper, "zvd": zvd_shaper,
              "ei": lambda w, z: ei_shaper(w, z, vtol=vtol)}
    if kind not in makers:
        raise InvalidParameterError(
            f"multi-mode shaper kind must be one of {', '.join(makers)}, got {kind!r}")
    if t_f is None:
        omega, zeta = goal_modes(arm, q)
    else:
        omega, zeta, _skipped = shaped_modes(arm, q, t_f, skip_below=skip_below)
    per_mode = [makers[kind](float(w), float(z)) for w, z in zip(omega, zeta, strict=True)]
    return _convolve(per_mode, kind), per_mode


# ------------------------------------------------------------------------------- the planners
def _shaped_base_duration(move: ArmMove, shaper_duration: float, fit: bool, name: str):
    if not fit:
        return move.t_f, True, ""
    base = move.t_f - shaper_duration
    if base < _MIN_BASE_S:
        return move.t_f, False, (
            f"{name}: the shaper lasts {shaper_duration:.4g} s, which leaves "
            f"{base:.4g} s (< {_MIN_BASE_S} s) of the {move.t_f:.4g} s move for the quintic; "
            f"the plan was not fitted and lasts {move.t_f + shaper_duration:.4g} s; raise t_f "
            f"above {shaper_duration + _MIN_BASE_S:.4g} s")
    return base, True, ""


def plan_multimode_shaped(move: ArmMove, *, kind: str = "zvd", fit_duration: bool = True,
                          vtol: float = 0.05, name: str | None = None,
                          skip_below: float = SKIP_BELOW) -> ArmPlan:
    """The quintic convolved with one ``kind`` shaper per held-motor mode of the goal pose.

    Parameters
    ----------
    move : ArmMove
    kind : {"zvd", "ei", "zv"}
        Shaper per mode.
    fit_duration : bool
        ``True`` (default): the quintic lasts ``move.t_f − shaper duration`` so the shaped plan
        ends at ``move.t_f``; ``False``: the quintic lasts ``move.t_f`` and the plan
        ``move.t_f + shaper duration``.
    vtol : float
        EI tolerance (``kind="ei"``).
    skip_below : float
        Modes the quintic over ``move.t_f`` already suppresses below this residual fraction
        are not shaped (:func:`shaped_modes`; listed in ``info["skipped_modes_hz"]``).
    """
    from flexjoint.trajectories.joint_space import JointSpacePlan
    from flexjoint.trajectories.polynomial import HOTP
    from flexjoint.trajectories.shaping import ShapedTrajectory

    label = name or f"{kind}-multimode"
    shaper, per_mode = multimode_shaper(move.arm, move.goal, kind, vtol=vtol, t_f=move.t_f,
                                        skip_below=skip_below)
    skipped = shaped_modes(move.arm, move.goal, move.t_f, skip_below=skip_below)[2]
    base_tf, ok, msg = _shaped_base_duration(move, shaper.duration, fit_duration, label)
    plan = JointSpacePlan([ShapedTrajectory(HOTP(0.0, base_tf, float(a), float(b)), shaper)
                           for a, b in zip(move.start, move.goal, strict=True)])
    info = {"shaper": shaper.to_dict(), "mode_frequencies_hz":
            [s.omega / (2 * math.pi) for s in per_mode],
            "mode_damping": [s.zeta for s in per_mode], "base_t_f_s": float(base_tf),
            "shaper_duration_s": shaper.duration, "impulses": len(shaper.times),
            "skipped_modes_hz": skipped}
    if ok:
        msg = (f"quintic over {base_tf:.4g} s convolved with {len(per_mode)} {kind.upper()} "
               f"shapers ({len(shaper.times)} impulses, {shaper.duration:.4g} s) of the goal "
               "pose's held-motor modes")
    return ArmPlan(label, plan, _static_reference(move, plan), "none", float(plan.t_f), ok,
                   msg, info)


def plan_zvd_multimode(move: ArmMove, *, fit_duration: bool = True,
                       skip_below: float = SKIP_BELOW) -> ArmPlan:
    """:func:`plan_multimode_shaped` with ZVD shapers (the ``zvd-multimode`` planner).

    Parameters
    ----------
    move : ArmMove
        The move (arm, start and goal [rad], nominal duration [s]).
    fit_duration : bool
        ``True``: the shaped plan ends at ``move.t_f``; ``False``: it lasts
        ``move.t_f`` plus the shaper's duration.
    skip_below : float
        Modes the quintic already suppresses below this residual fraction [-] are not
        shaped.

    Returns
    -------
    ArmPlan
        ``name="zvd-multimode"``; ``info`` holds the shaper, the mode frequencies [Hz] and
        the skipped modes.

    Examples
    --------
    >>> import numpy as np
    >>> import flexjoint as fj
    >>> arm = fj.ElasticJointArm.from_robot("planar2")
    >>> move = fj.ArmMove(arm, np.radians([0, 0]), np.radians([60, -30]), t_f=1.5)
    >>> plan = fj.plan_zvd_multimode(move)
    >>> plan.name, plan.duration_s, plan.success
    ('zvd-multimode', 1.5, True)
    """
    return plan_multimode_shaped(move, kind="zvd", fit_duration=fit_duration,
                                 skip_below=skip_below)


def plan_ei_multimode(move: ArmMove, *, fit_duration: bool = True, vtol: float = 0.05,
                      skip_below: float = SKIP_BELOW) -> ArmPlan:
    """:func:`plan_multimode_shaped` with EI shapers (``vtol`` 5 %; the ``ei-multimode``)."""
    return plan_multimode_shaped(move, kind="ei", fit_duration=fit_duration, vtol=vtol,
                                 skip_below=skip_below)


class TimeVaryingShapedPlan:
    """A joint-space plan shaped by an impulse train whose delays follow the path's modes.

    ``r_s(t) = Σ_j A_j r(t − τ_j(t))``, ``τ_j(t) = Σ_k i_{jk} h_k(t)`` (module docstring):
    ``evaluate(t, order)`` with ``order <= 2`` returns ``(order + 1, *t.shape, n)``.

    Parameters
    ----------
    base : JointSpacePlan
        The unshaped plan ``r`` (its pose schedules the delays).
    half_periods : callable
        ``t -> (h, ḣ, ḧ)`` each ``(*t.shape, m)``: per-mode half periods [s] and derivatives.
    amplitudes : ndarray, shape (p,)
        Impulse amplitudes (sum 1).
    indices : ndarray, shape (p, m)
        Half-period multiples of each impulse per mode.
    end_delay : float
        Delay of the last impulse at the goal pose [s].
    """

    max_order = 2

    def __init__(self, base, half_periods, amplitudes, indices, end_delay: float):
        self.base = base
        self._h = half_periods
        self.amplitudes = np.asarray(amplitudes, dtype=float)
        self.indices = np.asarray(indices, dtype=float)
        self.n_joints = base.n_joints
        self._tf = float(base.t_f + end_delay)
        # the joints are not separable polynomials: the compiled arm backends (which take a
        # JointSpacePlan of PolynomialTrajectory) see a non-polynomial plan and decline it
        self.trajectories = (self,)

    @property
    def t_f(self) -> float:
        return self._tf

    @property
    def start(self) -> np.ndarray:
        return self.base.start

    @property
    def end(self) -> np.ndarray:
        return self.base.end

    def delays(self, t) -> np.ndarray:
        """``τ_j(t)`` [s], shape ``(*t.shape, p)``."""
        h = self._h(np.asarray(t, dtype=float))[0]
        return h @ self.indices.T

    def evaluate(self, t, order: int = 2) -> np.ndarray:
        """Angles and derivatives, shape ``(order + 1, *np.shape(t), n)`` (``order <= 2``)."""
        if not 0 <= int(order) <= 2:
            raise InvalidParameterError(
                f"order must be 0, 1 or 2 for a time-varying shaped plan, got {order}")
        order = int(order)
        t = check_array("t", t)
        h, hd, hdd = self._h(t)
        out = np.zeros((order + 1, *t.shape, self.n_joints))
        for a, idx in zip(self.amplitudes, self.indices, strict=True):
            tau = h @ idx
            r = self.base.evaluate(t - tau, order)
            out[0] += a * r[0]
            if order >= 1:
                td = 1.0 - hd @ idx
                out[1] += a * r[1] * td[..., None]
            if order >= 2:
                out[2] += a * (r[2] * (td**2)[..., None] - r[1] * (hdd @ idx)[..., None])
        return out

    def __call__(self, t) -> np.ndarray:
        return self.evaluate(t, 0)[0]

    def __repr__(self) -> str:
        return (f"TimeVaryingShapedPlan(base={self.base!r}, impulses={self.amplitudes.size}, "
                f"t_f={self._tf!r})")


def _half_period_schedule(arm, pose_plan, zeta, n_poses: int, keep):
    """Clamped cubic splines of the per-mode damped half periods along ``pose_plan`` (vs t)."""
    from scipy.interpolate import CubicSpline

    from flexjoint.analysis.modes import held_motor_modes

    tb = float(pose_plan.t_f)
    tg = np.linspace(0.0, tb, n_poses)
    q = pose_plan.evaluate(tg, 0)[0]
    w2 = np.array([held_motor_modes(arm, qi).omega_squared for qi in q])
    if np.any(w2 <= 0.0):
        bad = int(np.argmax(np.any(w2 <= 0.0, axis=1)))
        raise InvalidParameterError(
            f"the path passes through {np.degrees(q[bad]).round(3).tolist()} deg, which is not "
            "a stable equilibrium with the motors held: time-varying shaping needs every pose "
            "of the path to have real modes; use zvd-multimode or flatness")
    half = math.pi / (np.sqrt(w2[:, keep]) * np.sqrt(1.0 - np.asarray(zeta) ** 2))
    spl = CubicSpline(tg, half, axis=0, bc_type="clamped")
    d1, d2 = spl.derivative(1), spl.derivative(2)
    h_end = half[-1]
    h_start = half[0]

    def h(t):
        t = np.asarray(t, dtype=float)
        tc = np.clip(t, 0.0, tb)
        inside = ((t >= 0.0) & (t <= tb))[..., None]
        val = np.where(t[..., None] < 0.0, h_start, np.where(t[..., None] > tb, h_end, spl(tc)))
        return val, np.where(inside, d1(tc), 0.0), np.where(inside, d2(tc), 0.0)

    return h, tg, half


def plan_time_varying_shaping(move: ArmMove, *, fit_duration: bool = True,
                              n_poses: int = 60, schedule: str = "shaped",
                              skip_below: float = SKIP_BELOW) -> ArmPlan:
    """Multi-mode ZVD shaping with delays scheduled on the modes along the path.

    See the module docstring for exactly what is implemented. ``fit_duration`` as in
    :func:`plan_multimode_shaped` (the goal-pose train sets the end of the plan).

    Parameters
    ----------
    move : ArmMove
        The move (arm, start and goal [rad], nominal duration [s]).
    fit_duration : bool
        ``True``: the plan ends at ``move.t_f``; ``False``: it lasts ``move.t_f`` plus the
        shaper's duration.
    n_poses : int
        Poses along the path at which the held-motor modes are computed.
    schedule : str
        How the shaper delays follow the modes along the path (module docstring).
    skip_below : float
        Modes already suppressed below this residual fraction [-] are not shaped.

    Returns
    -------
    ArmPlan
        ``name="time-varying-shaping"``.

    Examples
    --------
    >>> import numpy as np
    >>> import flexjoint as fj
    >>> arm = fj.ElasticJointArm.from_robot("planar2")
    >>> move = fj.ArmMove(arm, np.radians([0, 0]), np.radians([60, -30]), t_f=1.5)
    >>> plan = fj.plan_time_varying_shaping(move)
    >>> plan.name, plan.duration_s, plan.success
    ('time-varying-shaping', 1.5, True)
    """
    from flexjoint.trajectories.joint_space import joint_plan
    from flexjoint.trajectories.shaping import zvd_shaper

    label = "time-varying-shaping"
    omega, zeta, skipped = shaped_modes(move.arm, move.goal, move.t_f, skip_below=skip_below)
    keep = _mode_mask(goal_modes(move.arm, move.goal)[0], move.t_f, skip_below)
    per_mode = [zvd_shaper(float(w), float(z)) for w, z in zip(omega, zeta, strict=True)]
    m = len(per_mode)
    combos = list(itertools.product(range(3), repeat=m))
    amps = np.array([math.prod(per_mode[k].amplitudes[i] for k, i in enumerate(c))
                     for c in combos])
    idx = np.array(combos, dtype=float)
    end_delay = float(sum(s.duration for s in per_mode))
    base_tf, ok, msg = _shaped_base_duration(move, end_delay, fit_duration, label)
    base = joint_plan("quintic", move.start, move.goal, base_tf)
    if schedule == "shaped":
        from flexjoint.trajectories.joint_space import JointSpacePlan
        from flexjoint.trajectories.shaping import ShapedTrajectory

        goal_train = _convolve(per_mode, "zvd")
        pose_plan = JointSpacePlan([ShapedTrajectory(tr, goal_train)
                                    for tr in base.trajectories])
    elif schedule == "base":
        pose_plan = base
    else:
        raise InvalidParameterError(
            f"schedule must be 'shaped' or 'base', got {schedule!r}")
    h, tg, half = _half_period_schedule(move.arm, pose_plan, zeta, n_poses, keep)
    plan = TimeVaryingShapedPlan(base, h, amps / amps.sum(), idx, end_delay)
    freqs = 1.0 / (2.0 * half * np.sqrt(1.0 - zeta**2))
    info = {"base_t_f_s": float(base_tf), "shaper_duration_s": end_delay, "impulses": len(amps),
            "schedule": schedule, "skipped_modes_hz": skipped,
            "schedule_t_s": tg.tolist(), "schedule_frequencies_hz": freqs.tolist(),
            "mode_damping": zeta.tolist()}
    if ok:
        msg = (f"quintic over {base_tf:.4g} s shaped by {m} ZVD shapers whose delays follow "
               f"the held-motor modes along the path ({freqs.min(axis=0).round(3).tolist()}.."
               f"{freqs.max(axis=0).round(3).tolist()} Hz)")
    return ArmPlan(label, plan, _static_reference(move, plan), "none", float(plan.t_f), ok,
                   msg, info)


def plan_flatness(move: ArmMove, *, t_f: float | None = None) -> ArmPlan:
    """``flat9`` link plan with the exact (flatness) feed-forward motor reference.

    On the nominal model (``D = 0``) the links follow the plan exactly: zero residual. With
    joint damping the exact reading does not exist; the plan then falls back to the static
    reference and says so (``success=False``).

    Parameters
    ----------
    move : ArmMove
        The move (arm, start and goal [rad], nominal duration [s]).
    t_f : float, optional
        Duration [s] (default ``move.t_f``).

    Returns
    -------
    ArmPlan
        ``name="flatness"``; ``motor_reference`` is the exact
        :class:`~flexjoint.ArmMotorReference` (``θ_d = q_d + K⁻¹(M q̈_d + c + g)``).

    Examples
    --------
    >>> import numpy as np
    >>> import flexjoint as fj
    >>> arm = fj.ElasticJointArm.from_robot("planar2")
    >>> move = fj.ArmMove(arm, np.radians([0, 0]), np.radians([60, -30]), t_f=1.5)
    >>> plan = fj.plan_flatness(move)
    >>> plan.name, plan.duration_s, plan.success
    ('flatness', 1.5, True)
    """
    from flexjoint.trajectories.arm_feedforward import ArmMotorReference
    from flexjoint.trajectories.joint_space import joint_plan

    tf = move.t_f if t_f is None else check_positive("t_f", t_f, unit="s")
    plan = joint_plan("flat9", move.start, move.goal, tf)
    if np.any(np.asarray(move.arm.D) != 0.0):
        return ArmPlan("flatness", plan, ArmMotorReference(move.arm, plan, "static"), "none",
                       float(tf), False,
                       "flatness: the exact feed-forward needs joint damping D = 0 (with D != 0 "
                       "the deflection follows a filter); fell back to the static reference",
                       {"t_f_s": float(tf), "mode": "static"})
    return ArmPlan("flatness", plan, ArmMotorReference(move.arm, plan, "exact"), "none",
                   float(tf), True, f"flat9 over {tf:.6g} s with the exact feed-forward",
                   {"t_f_s": float(tf), "mode": "exact"})


# plan_quintic and _static_reference live in arm_problem (arm_pso uses them too: no cycle)
def _hotp_pso(move: ArmMove, **kw) -> ArmPlan:
    from flexjoint.optimize.arm_pso import plan_hotp_pso

    return plan_hotp_pso(move, **kw)


def _robust_minmax(move: ArmMove, **kw) -> ArmPlan:
    from flexjoint.optimize.arm_pso import plan_robust_minmax

    return plan_robust_minmax(move, **kw)


#: planner name -> ``f(move, **options) -> ArmPlan`` (the ``flexjoint arm compare`` order)
PLANNERS = {
    "quintic": plan_quintic,
    "hotp-pso": _hotp_pso,
    "zvd-multimode": plan_zvd_multimode,
    "ei-multimode": plan_ei_multimode,
    "time-varying-shaping": plan_time_varying_shaping,
    "flatness": plan_flatness,
    "robust-minmax": _robust_minmax,
}

#: planners that take a random ``seed=``
SEEDED = ("hotp-pso", "robust-minmax")


def get_planner(name: str):
    """The planner called ``name`` (clear error listing the names otherwise)."""
    try:
        return PLANNERS[name]
    except KeyError:
        raise InvalidParameterError(
            f"unknown planner {name!r}; use one of {', '.join(PLANNERS)}") from None


# ---------------------------------------------------------------------------- minimum duration
def _simulate_verdict(move: ArmMove, plan: ArmPlan, sim_kw):
    """``(residual [rad], peak torque per joint [N·m])`` of ``plan`` by simulation."""
    from flexjoint.analysis.arm_vibration import simulated_residual
    from flexjoint.errors import SimulationDivergedError

    try:
        r = simulated_residual(move, plan, **sim_kw)
    except SimulationDivergedError:
        return math.inf, np.full(move.n_joints, math.inf)
    return float(r.residual_rad), np.asarray(r.info["peak_motor_torque_Nm"], dtype=float)


def default_torque_limit(move: ArmMove, *, fraction: float = 0.9, t_f: float = 1.5,
                         sim_options: dict | None = None) -> np.ndarray:
    """``fraction`` × the simulated peak motor torque per joint of the quintic over ``t_f``.

    The issue's default limit: 90 % of the quintic's peak torque at ``t_f = 1.5 s`` (closed
    loop with ``move.controller``, nominal model) [N·m].
    """
    q = plan_quintic(dataclasses.replace(move, t_f=t_f, torque_limit=None))
    _res, peak = _simulate_verdict(dataclasses.replace(move, t_f=t_f), q, sim_options or {})
    return fraction * peak


@dataclass
class MinimumDuration:
    """Result of :func:`minimum_duration`.

    Attributes
    ----------
    planner : str
    success : bool
        ``False`` when no duration in the searched range met every constraint; ``message``
        names the constraint that failed.
    duration_s : float
        Shortest feasible total duration found [s] (NaN when ``success`` is False).
    t_f_s : float
        The ``move.t_f`` given to the planner at that duration [s].
    residual_rad : float
        Simulated residual at that duration [rad].
    peak_motor_torque_Nm : list of float
        Simulated peak motor torque per joint at that duration.
    torque_limit_Nm : list of float
    residual_max_rad : float
    evaluations : list of dict
        Every duration tried (``t_f_s``, ``duration_s``, ``residual_rad``, ``peak...``,
        ``feasible``, ``violates``).
    message : str

    Examples
    --------
    >>> import numpy as np
    >>> import flexjoint as fj
    >>> arm = fj.ElasticJointArm.from_robot("planar2")
    >>> move = fj.ArmMove(arm, np.radians([0, 0]), np.radians([60, -30]), t_f=1.5)
    >>> best = fj.minimum_duration("quintic", move, residual_max=5e-3,
    ...                            torque_limit=[20.0, 5.0], n_grid=4, rel_tol=0.1)
    >>> best.planner, best.success, best.residual_max_rad
    ('quintic', True, 0.005)
    """

    planner: str
    success: bool
    duration_s: float
    t_f_s: float
    residual_rad: float
    peak_motor_torque_Nm: list
    torque_limit_Nm: list
    residual_max_rad: float
    evaluations: list = field(default_factory=list)
    message: str = ""

    def to_dict(self) -> dict[str, Any]:
        """The fields as a plain dict (JSON friendly; keys carry their units).

        Returns
        -------
        dict

        Examples
        --------
        >>> import numpy as np
        >>> import flexjoint as fj
        >>> arm = fj.ElasticJointArm.from_robot("planar2")
        >>> move = fj.ArmMove(arm, np.radians([0, 0]), np.radians([60, -30]), t_f=1.5)
        >>> d = fj.minimum_duration("quintic", move, residual_max=5e-3,
        ...                         torque_limit=[20.0, 5.0], n_grid=4, rel_tol=0.1).to_dict()
        >>> d["planner"], d["success"], d["torque_limit_Nm"]
        ('quintic', True, [20.0, 5.0])
        """
        return dataclasses.asdict(self)


def minimum_duration(planner, move: ArmMove, *, residual_max: float = 1e-3, torque_limit=None,
                     t_min: float | None = None, t_max: float | None = None,
                     n_grid: int = 16, rel_tol: float = 0.01, planner_options=None,
                     sim_options: dict | None = None) -> MinimumDuration:
    """Shortest duration of ``planner`` with residual ≤ ``residual_max`` under torque limits.

    The verdict of every candidate is by simulation (``simulated_residual`` with
    ``move.controller`` on the nominal arm, no saturation): feasible when the plan succeeded,
    its residual is ≤ ``residual_max`` and its peak motor torque is ≤ the limit on every joint.
    The residual is not monotone in the duration (a quintic has notches), so the search first
    scans ``n_grid`` geometric durations in ``[t_min, t_max]`` and then bisects between the
    shortest feasible grid point and the infeasible one below it (to ``rel_tol``).

    Parameters
    ----------
    planner : str or callable
        A :data:`PLANNERS` name or ``f(move, **options) -> ArmPlan``; it is given
        ``move.t_f`` = the candidate duration.
    move : ArmMove
    residual_max : float
        Residual bound [rad] (default 1e-3).
    torque_limit : array_like, optional
        Per-joint limits [N·m]; default ``move.torque_limit``, else
        :func:`default_torque_limit` (90 % of the quintic's peak at 1.5 s).
    t_min, t_max : float, optional
        Search range of ``move.t_f`` [s] (default ``0.15 · move.t_f`` .. ``3 · move.t_f``).
    n_grid : int
        Durations scanned before bisection.
    rel_tol : float
        Relative bracket width at which the bisection stops.
    planner_options : dict, optional
        Extra keywords for the planner (e.g. ``seed``).
    sim_options : dict, optional
        Keywords of ``simulated_residual`` (e.g. ``dt``).

    Returns
    -------
    MinimumDuration
        ``success=False`` with the violated constraint when no duration in the range is
        feasible.

    Examples
    --------
    >>> import numpy as np
    >>> import flexjoint as fj
    >>> arm = fj.ElasticJointArm.from_robot("planar2")
    >>> move = fj.ArmMove(arm, np.radians([0, 0]), np.radians([60, -30]), t_f=1.5)
    >>> best = fj.minimum_duration("quintic", move, residual_max=5e-3,
    ...                            torque_limit=[20.0, 5.0], n_grid=4, rel_tol=0.1)
    >>> best.success, round(best.duration_s, 2)                       # [s]
    (True, 1.13)
    >>> best.residual_rad <= 5e-3, len(best.evaluations)
    (True, 7)
    """
    name = planner if isinstance(planner, str) else getattr(planner, "__name__", "planner")
    fn = get_planner(planner) if isinstance(planner, str) else planner
    residual_max = check_positive("residual_max", residual_max, unit="rad")
    n = move.n_joints
    if torque_limit is None:
        torque_limit = move.torque_limit
    sim_kw = dict(sim_options or {})
    if torque_limit is None:
        lim = default_torque_limit(move, sim_options=sim_kw)
    else:
        lim = np.broadcast_to(np.asarray(torque_limit, dtype=float), (n,)).copy()
        if not np.all(lim > 0.0):
            raise InvalidParameterError(
                f"torque_limit must be positive [N·m] per joint, got {lim.tolist()}")
    lo = 0.15 * move.t_f if t_min is None else check_positive("t_min", t_min, unit="s")
    hi = 3.0 * move.t_f if t_max is None else check_positive("t_max", t_max, unit="s")
    if not lo < hi:
        raise InvalidParameterError(f"t_min must be < t_max, got {lo!r} >= {hi!r} s")
    opts = dict(planner_options or {})
    evals: list[dict] = []
    cache: dict[float, dict] = {}

    def check(tf: float) -> dict:
        if tf in cache:
            return cache[tf]
        mv = dataclasses.replace(move, t_f=float(tf), torque_limit=lim)
        plan = fn(mv, **opts)
        res, peak = _simulate_verdict(mv, plan, sim_kw)
        violates = []
        if not plan.success:
            violates.append(f"planner: {plan.message}")
        if not (math.isfinite(res) and res <= residual_max):
            violates.append(f"residual {res:.3g} rad > {residual_max:.3g} rad")
        over = np.flatnonzero(~(peak <= lim * (1.0 + 1e-9)))
        for j in over:
            violates.append(f"joint {j + 1} peak torque {peak[j]:.4g} N·m > limit "
                            f"{lim[j]:.4g} N·m")
        e = {"t_f_s": float(tf), "duration_s": float(plan.duration_s), "residual_rad": res,
             "peak_motor_torque_Nm": peak.tolist(), "feasible": not violates,
             "violates": violates}
        cache[tf] = e
        evals.append(e)
        return e

    grid = np.geomspace(lo, hi, int(n_grid))
    first = None
    for i, tf in enumerate(grid):
        if check(float(tf))["feasible"]:
            first = i
            break
    if first is None:
        worst = evals[-1]
        return MinimumDuration(
            name, False, float("nan"), float("nan"), float("nan"), [], lim.tolist(),
            residual_max, evals,
            f"{name}: no duration in [{lo:.4g}, {hi:.4g}] s meets the constraints; at the "
            f"longest ({hi:.4g} s): " + "; ".join(worst["violates"])
            + "; raise the torque limit, the residual bound or t_max")
    good = float(grid[first])
    if first == 0:
        msg = (f"{name}: already feasible at t_min = {lo:.4g} s (the search range's lower "
               "end); lower t_min to search further")
    else:
        bad = float(grid[first - 1])
        while (good - bad) > rel_tol * good:
            mid = 0.5 * (good + bad)
            if check(mid)["feasible"]:
                good = mid
            else:
                bad = mid
        reason = "; ".join(cache[bad]["violates"])
        msg = (f"{name}: shortest feasible duration {cache[good]['duration_s']:.4g} s "
               f"(t_f {good:.4g} s); just below ({bad:.4g} s): {reason}")
    best = cache[good]
    return MinimumDuration(name, True, best["duration_s"], good, best["residual_rad"],
                           best["peak_motor_torque_Nm"], lim.tolist(), residual_max,
                           sorted(evals, key=lambda e: e["t_f_s"]), msg)
