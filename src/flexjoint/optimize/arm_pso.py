"""PSO planners of an elastic-joint arm on the modal residual estimate (issue 12, item 3).

Both planners optimise per-joint polynomial link plans with the existing particle swarm
(:func:`flexjoint.optimize.pso.pso`) on the fast modal estimate
(:func:`flexjoint.analysis.arm_vibration.modal_residual`, adiabatic modes along the plan,
``method="bound"``) and then check the winner by nonlinear simulation
(:func:`~flexjoint.analysis.arm_vibration.simulated_residual`); ``ArmPlan.info`` holds both.

* :func:`plan_hotp_pso` -- the paper's method generalised: one HOTP (eq. 47: ``ε6`` and
  ``t_f``) per joint, or one shared ``t_f``; the motors track the static reference
  ``θ_d = q_d + K⁻¹ g(q_d)`` (eq. 18).
* :func:`plan_robust_minmax` -- min over plans of the max modal residual over the robustness
  band of the move (stiffness ``stiffness_band``, payload ``payload_scale``), with a richer
  per-joint family ``p = quintic − τ³(1−τ)³ (ε_a + ε_b (2τ − 1))`` (``ε_b = 0``: the HOTP).

A run whose swarm is still improving at the end (relative change of the best cost over the
last quarter of the iterations above ``ftol``) returns ``success=False`` with a message that
says so, as does a plan that violates the move's torque limit in the simulated check.
Randomness only through ``seed`` (recorded in ``info``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from flexjoint.analysis.arm_vibration import (
    modal_residual,
    perturbed_arm,
    simulated_residual,
)
from flexjoint.errors import InvalidParameterError, check_int, check_positive
from flexjoint.optimize.arm_problem import ArmMove, ArmPlan
from flexjoint.optimize.pso import pso
from flexjoint.trajectories.arm_feedforward import ArmMotorReference
from flexjoint.trajectories.joint_space import JointSpacePlan
from flexjoint.trajectories.polynomial import HOTP, PolynomialTrajectory

__all__ = ["plan_hotp_pso", "plan_robust_minmax", "robust_family_coefficients",
           "band_scenarios"]

_QUINTIC = np.array([0.0, 0.0, 0.0, 10.0, -15.0, 6.0, 0.0, 0.0])
_BUMP = np.array([0.0, 0.0, 0.0, 1.0, -3.0, 3.0, -1.0, 0.0])              # τ³(1−τ)³
_BUMP_ODD = np.array([0.0, 0.0, 0.0, -1.0, 5.0, -9.0, 7.0, -2.0])         # τ³(1−τ)³(2τ−1)


def robust_family_coefficients(eps_a: float, eps_b: float) -> np.ndarray:
    """Ascending coefficients of ``p = quintic − τ³(1−τ)³ (ε_a + ε_b (2τ − 1))`` (degree 7).

    ``ε_b = 0`` is the HOTP of eq. 47 with ``ε6 = ε_a``.
    """
    return _QUINTIC - float(eps_a) * _BUMP - float(eps_b) * _BUMP_ODD


def band_scenarios(move: ArmMove, *, n_stiffness: int = 5) -> list[tuple[str, float, float]]:
    """``(label, stiffness_scale, payload_scale)`` of the robustness band of ``move``.

    ``n_stiffness`` scales spread evenly over ``move.stiffness_band`` (nominal included when
    odd) at the nominal payload, plus the payload case at nominal stiffness.
    """
    n_stiffness = check_int("n_stiffness", n_stiffness, minimum=2)
    lo, hi = move.stiffness_band
    out = [(f"stiffness x{s:.4g}", float(s), 1.0) for s in np.linspace(lo, hi, n_stiffness)]
    if move.payload_scale != 1.0:
        out.append((f"payload x{move.payload_scale:.4g}", 1.0, float(move.payload_scale)))
    return out


def _converged(history: np.ndarray, ftol: float) -> tuple[bool, float]:
    k = max(1, len(history) // 4)
    old, new = float(history[-1 - k]), float(history[-1])
    change = (old - new) / max(abs(old), 1e-300)
    return change <= ftol, change


def _check_swarm(n_particles, iterations, ftol):
    return (check_int("n_particles", n_particles, minimum=2),
            check_int("iterations", iterations, minimum=4),
            check_positive("ftol", ftol))


def _tf_bounds(move: ArmMove, tf_bounds):
    if tf_bounds is None:
        return (0.6 * move.t_f, move.t_f)
    lo, hi = (float(v) for v in tf_bounds)
    if not 0.0 < lo < hi or not math.isfinite(hi):
        raise InvalidParameterError(
            f"tf_bounds must be (low, high) with 0 < low < high [s], got {tf_bounds}")
    return lo, hi


def _static_plan(move: ArmMove, trajs, name: str, info: dict) -> ArmPlan:
    lp = JointSpacePlan(trajs)
    ref = ArmMotorReference(move.arm, lp, "static")
    return ArmPlan(name=name, link_plan=lp, motor_reference=ref, feedforward="none",
                   duration_s=float(lp.t_f), info=info)


def _verify(move: ArmMove, plan: ArmPlan, scenarios, *, controller=None) -> dict[str, Any]:
    """Simulated and modal residuals of ``plan`` on each scenario (label -> numbers)."""
    from flexjoint.errors import SimulationDivergedError

    out = {}
    for label, ks, ps in scenarios:
        true = perturbed_arm(move.arm, stiffness_scale=ks, payload_scale=ps)
        est = modal_residual(true, plan, model=move.arm, settle=move.settle)
        row: dict[str, Any] = {"modal_rad": est.residual_rad}
        for key, ctrl in (("simulated", controller), ("ideal_motor", "ideal-motor")):
            try:
                sim = simulated_residual(move, plan, arm=true, controller=ctrl)
            except SimulationDivergedError as exc:
                row[f"{key}_rad"] = float("inf")
                row[f"{key}_message"] = str(exc)
                continue
            row[f"{key}_rad"] = sim.residual_rad
            row[f"{key}_controller"] = sim.info["controller"]
            if key == "simulated":
                row["peak_motor_torque_Nm"] = sim.info["peak_motor_torque_Nm"]
                row["backend"] = sim.info["backend"]
        out[label] = row
    return out


def _torque_ok(move: ArmMove, checks: dict) -> tuple[bool, str]:
    if move.torque_limit is None:
        return True, ""
    nominal = next(iter(checks.values()))
    if "peak_motor_torque_Nm" not in nominal:
        return False, "the simulated check diverged: " + nominal.get("simulated_message", "")
    peak = np.asarray(nominal["peak_motor_torque_Nm"])
    over = np.flatnonzero(peak > move.torque_limit)
    if over.size:
        j = int(over[0])
        return False, (f"joint {j + 1} needs {peak[j]:.4g} N·m > its limit "
                       f"{move.torque_limit[j]:.4g} N·m; allow a longer duration (tf_bounds)")
    return True, ""


def plan_hotp_pso(move: ArmMove, *, seed=0, shared_tf: bool = False, tf_bounds=None,
                  eps6_bounds=(-10.0, 10.0), n_particles: int = 24, iterations: int = 40,
                  ftol: float = 0.05, verify: bool = True, modes: str = "adiabatic",
                  controller=None) -> ArmPlan:
    """Per-joint HOTP (ε6, t_f) optimised by PSO on the modal residual estimate.

    Parameters
    ----------
    move : ArmMove
        The move (nominal arm, start, goal, duration ``t_f``, settle window...).
    seed : int, Generator or None
        Randomness of the swarm (recorded in ``info["seed"]``).
    shared_tf : bool
        One ``t_f`` for every joint (else one per joint).
    tf_bounds : (float, float), optional
        Search range of each ``t_f`` [s] (default ``(0.6 t_f, t_f)``: never longer than the
        move's duration).
    eps6_bounds : (float, float)
        Search range of each ε6 [-] (|ε6| <= 10 keeps every HOTP monotone).
    n_particles, iterations : int
        Swarm size and iterations.
    ftol : float
        Convergence test: relative improvement of the best cost over the last quarter of the
        iterations must be <= ``ftol``.
    verify : bool
        Check the winner by simulation (nominal arm) and put both numbers in ``info``.
    modes : str
        ``modes=`` of :func:`~flexjoint.analysis.arm_vibration.modal_residual`.
    controller : Controller or str, optional
        Controller of the simulated check (default: the move's).

    Returns
    -------
    ArmPlan
        ``name="hotp-pso"``; ``info``: ``eps6``, ``t_f``, ``modal_residual_rad``,
        ``simulated_residual_rad``, ``pso`` (history...), ``seed``.
    """
    if not isinstance(move, ArmMove):
        raise InvalidParameterError(f"move must be an ArmMove, got {type(move).__name__}")
    n_particles, iterations, ftol = _check_swarm(n_particles, iterations, ftol)
    n = move.n_joints
    lo, hi = _tf_bounds(move, tf_bounds)
    e_lo, e_hi = (float(v) for v in eps6_bounds)
    n_tf = 1 if shared_tf else n
    bounds = [(e_lo, e_hi)] * n + [(lo, hi)] * n_tf

    def build(x):
        tfs = np.full(n, x[n]) if shared_tf else x[n:]
        return [HOTP(float(x[j]), float(tfs[j]), float(move.start[j]), float(move.goal[j]))
                for j in range(n)]

    def cost(x):
        plan = _static_plan(move, build(x), "hotp-pso", {})
        return modal_residual(move.arm, plan, method="bound", modes=modes,
                              settle=move.settle).residual_rad

    def objective(X):
        return np.array([cost(x) for x in X])

    res = pso(objective, bounds, n_particles=n_particles, iterations=iterations, rng=seed)
    x = res.best_position
    ok, change = _converged(res.history, ftol)
    tfs = np.full(n, x[n]) if shared_tf else x[n:]
    info: dict[str, Any] = {
        "eps6": [float(v) for v in x[:n]], "t_f": [float(v) for v in tfs],
        "shared_tf": bool(shared_tf), "seed": res.seed, "modes": modes,
        "modal_bound_rad": float(res.best_cost),
        "pso": {"history": res.history.tolist(), "n_evaluations": res.n_evaluations,
                "n_particles": n_particles, "iterations": iterations,
                "bounds": res.bounds.tolist(), "final_relative_change": change}}
    plan = _static_plan(move, build(x), "hotp-pso", info)
    info["modal_residual_rad"] = modal_residual(move.arm, plan, modes=modes,
                                                settle=move.settle).residual_rad
    messages = []
    if not ok:
        messages.append(f"PSO did not converge: the best modal residual still fell by "
                        f"{change:.1%} over the last quarter of {iterations} iterations; "
                        "raise iterations or n_particles")
    if verify:
        checks = _verify(move, plan, [("nominal", 1.0, 1.0)], controller=controller)
        info["simulated_residual_rad"] = checks["nominal"]["simulated_rad"]
        info["checks"] = checks
        tok, why = _torque_ok(move, checks)
        if not tok:
            messages.append(why)
            ok = False
    plan.success = bool(ok)
    plan.message = "; ".join(messages) if messages else (
        f"converged: modal residual {info['modal_residual_rad']:.3g} rad"
        + (f", simulated {info['simulated_residual_rad']:.3g} rad" if verify else ""))
    return plan


def plan_robust_minmax(move: ArmMove, *, seed=0, shared_tf: bool = False, tf_bounds=None,
                       eps_bounds=(-10.0, 10.0), n_particles: int = 30, iterations: int = 50,
                       ftol: float = 0.05, n_stiffness: int = 5, verify: bool = True,
                       modes: str = "adiabatic", controller=None) -> ArmPlan:
    """Min over plans of the max modal residual over the move's robustness band (PSO).

    Per joint ``p = quintic − τ³(1−τ)³ (ε_a + ε_b (2τ − 1))`` over ``t_f`` (per joint or
    shared); the cost of a plan is the largest modal bound over :func:`band_scenarios`
    (the true arm perturbed, the motor reference computed on the nominal model). The final
    verdict is by simulation on the band's corners (``stiffness_band`` low/high, nominal,
    payload): ``info["checks"]``.

    Parameters are those of :func:`plan_hotp_pso`, plus ``eps_bounds`` (range of ``ε_a`` and
    ``ε_b``) and ``n_stiffness`` (stiffness samples of the band in the cost).

    Returns
    -------
    ArmPlan
        ``name="robust-minmax"``; ``info``: ``eps_a``, ``eps_b``, ``t_f``,
        ``worst_modal_bound_rad``, ``checks`` (per scenario: simulated and modal residual).
    """
    if not isinstance(move, ArmMove):
        raise InvalidParameterError(f"move must be an ArmMove, got {type(move).__name__}")
    n_particles, iterations, ftol = _check_swarm(n_particles, iterations, ftol)
    n = move.n_joints
    lo, hi = _tf_bounds(move, tf_bounds)
    e_lo, e_hi = (float(v) for v in eps_bounds)
    n_tf = 1 if shared_tf else n
    bounds = [(e_lo, e_hi)] * (2 * n) + [(lo, hi)] * n_tf
    scen = band_scenarios(move, n_stiffness=n_stiffness)
    arms = [perturbed_arm(move.arm, stiffness_scale=ks, payload_scale=ps) for _, ks, ps in scen]

    def build(x):
        tfs = np.full(n, x[2 * n]) if shared_tf else x[2 * n:]
        return [PolynomialTrajectory(robust_family_coefficients(x[j], x[n + j]), float(tfs[j]),
                                     float(move.start[j]), float(move.goal[j]))
                for j in range(n)]

    def cost(x):
        plan = _static_plan(move, build(x), "robust-minmax", {})
        return max(modal_residual(a, plan, model=move.arm, method="bound", modes=modes,
                                  settle=move.settle).residual_rad for a in arms)

    def objective(X):
        return np.array([cost(x) for x in X])

    res = pso(objective, bounds, n_particles=n_particles, iterations=iterations, rng=seed)
    x = res.best_position
    ok, change = _converged(res.history, ftol)
    tfs = np.full(n, x[2 * n]) if shared_tf else x[2 * n:]
    info: dict[str, Any] = {
        "eps_a": [float(v) for v in x[:n]], "eps_b": [float(v) for v in x[n:2 * n]],
        "t_f": [float(v) for v in tfs], "shared_tf": bool(shared_tf), "seed": res.seed,
        "modes": modes, "scenarios": [s[0] for s in scen],
        "worst_modal_bound_rad": float(res.best_cost),
        "pso": {"history": res.history.tolist(), "n_evaluations": res.n_evaluations,
                "n_particles": n_particles, "iterations": iterations,
                "bounds": res.bounds.tolist(), "final_relative_change": change}}
    plan = _static_plan(move, build(x), "robust-minmax", info)
    messages = []
    if not ok:
        messages.append(f"PSO did not converge: the worst-case modal residual still fell by "
                        f"{change:.1%} over the last quarter of {iterations} iterations; "
                        "raise iterations or n_particles")
    if verify:
        lo_s, hi_s = move.stiffness_band
        corners = [("nominal", 1.0, 1.0), (f"stiffness x{lo_s:.4g}", lo_s, 1.0),
                   (f"stiffness x{hi_s:.4g}", hi_s, 1.0)]
        if move.payload_scale != 1.0:
            corners.append((f"payload x{move.payload_scale:.4g}", 1.0, move.payload_scale))
        checks = _verify(move, plan, corners, controller=controller)
        info["checks"] = checks
        info["simulated_residual_rad"] = checks["nominal"]["simulated_rad"]
        info["worst_simulated_residual_rad"] = max(c["simulated_rad"] for c in checks.values())
        tok, why = _torque_ok(move, checks)
        if not tok:
            messages.append(why)
            ok = False
    plan.success = bool(ok)
    plan.message = "; ".join(messages) if messages else (
        f"converged: worst modal bound over the band {res.best_cost:.3g} rad"
        + (f", worst simulated {info['worst_simulated_residual_rad']:.3g} rad"
           if verify else ""))
    return plan
