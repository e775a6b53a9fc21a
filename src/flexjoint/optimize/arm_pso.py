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

When the plan is checked with the ``pd-feedforward`` loop, the estimate is the one in that
loop (``modal_residual(..., loop=)``, ``loop="auto"``) and, for closed-form links, the
swarm's best is refined on the simulated closed loop (``refine="auto"`` -> ``"closed-loop"``:
every band corner normalised by the quintic's residual over its target factor).

A run whose swarm has not converged (the best cost still fell by more than ``ftol`` over the
last quarter of the iterations, or the final swarm still spans more than 10 % of the box in
some dimension) and whose local least-squares polish did not converge either returns
``success=False`` with a message that says so, as does a plan that violates the move's torque
limit in the simulated check.
Randomness only through ``seed`` (recorded in ``info``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from flexjoint.analysis.arm_vibration import (
    modal_bounds,
    modal_residual,
    perturbed_arm,
    simulated_residual,
)
from flexjoint.errors import InvalidParameterError, check_int, check_positive
from flexjoint.optimize.arm_problem import ArmMove, ArmPlan, plan_quintic
from flexjoint.optimize.pso import pso
from flexjoint.trajectories.arm_feedforward import ArmMotorReference
from flexjoint.trajectories.joint_space import JointSpacePlan
from flexjoint.trajectories.polynomial import HOTP, PolynomialTrajectory

__all__ = ["plan_hotp_pso", "plan_robust_minmax", "robust_family_coefficients",
           "band_scenarios"]

_QUINTIC = np.array([0.0, 0.0, 0.0, 10.0, -15.0, 6.0])
_BUMP = np.array([0.0, 0.0, 0.0, 1.0, -3.0, 3.0, -1.0])                   # τ³(1−τ)³


def _bump_term(m: int) -> np.ndarray:
    """Ascending coefficients of ``τ³(1−τ)³ P_m(2τ − 1)`` (``P_m``: Legendre polynomial)."""
    from numpy.polynomial import legendre, polynomial

    leg = legendre.leg2poly(np.eye(m + 1)[m])            # P_m(u), ascending in u
    # substitute u = 2τ − 1
    pm = np.zeros(1)
    for k, c in enumerate(leg):
        pm = polynomial.polyadd(pm, c * polynomial.polypow([-1.0, 2.0], k))
    return polynomial.polymul(_BUMP, pm)


def robust_family_coefficients(eps) -> np.ndarray:
    """Ascending coefficients of ``p = quintic − τ³(1−τ)³ Σ_m ε_m P_m(2τ − 1)``.

    ``eps`` : sequence of float, the coefficients ``ε_0, ε_1, ...`` of the Legendre
    polynomials ``P_m`` (``[ε6]`` alone is the HOTP of eq. 47). Rest to rest: ``p(0) = 0``,
    ``p(1) = 1``, first and second derivatives zero at both ends for any ``ε``.
    """
    eps = np.atleast_1d(np.asarray(eps, dtype=float))
    out = np.zeros(7 + eps.size)
    out[:6] += _QUINTIC
    for m, e in enumerate(eps):
        t = _bump_term(m)
        out[:t.size] -= e * t
    return out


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


def _converged(res, ftol: float, xtol: float = 0.1) -> tuple[bool, float, float]:
    """Swarm convergence: the best cost fell by <= ``ftol`` (relative) over the last quarter
    of the iterations and the final swarm spans <= ``xtol`` of the box in every dimension."""
    history = res.history
    k = max(1, len(history) // 4)
    old, new = float(history[-1 - k]), float(history[-1])
    change = (old - new) / max(abs(old), 1e-300)
    final = res.positions[-1]
    span = res.bounds[:, 1] - res.bounds[:, 0]
    spread = float(np.max((final.max(axis=0) - final.min(axis=0)) / span))
    return (change <= ftol and spread <= xtol), change, spread


def _check_planner(move, n_particles, iterations, ftol, tf_bounds):
    """The PSO planners' common arguments, validated: ``(n_particles, iterations, ftol,
    t_f lower bound, t_f upper bound)``."""
    if not isinstance(move, ArmMove):
        raise InvalidParameterError(f"move must be an ArmMove, got {type(move).__name__}")
    return (*_check_swarm(n_particles, iterations, ftol), *_tf_bounds(move, tf_bounds))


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


def _verify(move: ArmMove, plan: ArmPlan, scenarios, *, controller=None,
            loop=None) -> dict[str, Any]:
    """Simulated and modal residuals of ``plan`` on each scenario (label -> numbers).

    The ideal-motor simulation (``ideal_motor_rad``: the modal estimate's own motion model,
    informative only) runs for closed-form links; for URDF links (slow: a UR5 run costs
    several times the closed-loop kernel, evaluating the reference in Python) the row says
    it was not run."""
    from flexjoint.errors import SimulationDivergedError
    from flexjoint.models.links import Planar2Links, SingleLink

    runs = [("simulated", controller)]
    if isinstance(move.arm.links, (Planar2Links, SingleLink)):
        runs.append(("ideal_motor", "ideal-motor"))
    out = {}
    for label, ks, ps in scenarios:
        true = perturbed_arm(move.arm, stiffness_scale=ks, payload_scale=ps)
        est = modal_residual(true, plan, model=move.arm, settle=move.settle, loop=loop)
        row: dict[str, Any] = {"modal_rad": est.residual_rad}
        if len(runs) == 1:
            row["ideal_motor_message"] = ("not run: URDF links (the ideal-motor check is "
                                          "informative only and slow there)")
        for key, ctrl in runs:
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


def _swarm_and_polish(cost, vector, bounds, *, n_particles, iterations, seed, ftol,
                      polish_nfev, batch=None):
    """PSO of ``cost`` over ``bounds``, then (``vector`` given) the least-squares polish of
    the swarm's best. Returns ``(res, ok, change, spread, x, best, polish_info)``; ``ok``: the
    swarm converged or the polish (a converged local refinement of its best) did.

    ``batch(X) -> (costs (p,), vectors (p, v))``, when given, evaluates a whole swarm (and
    the polish's finite-difference Jacobian columns) in one call; it must agree with
    ``cost``/``vector`` point by point."""
    def objective(X):
        if batch is not None:
            return batch(np.asarray(X, dtype=float))[0]
        return np.array([cost(x) for x in X])

    res = pso(objective, bounds, n_particles=n_particles, iterations=iterations, rng=seed,
              record_positions=True)
    ok, change, spread = _converged(res, ftol)
    x, best, pol = res.best_position, float(res.best_cost), {"used": False}
    if vector is not None:
        x, best, pol = _polish(cost, vector, x, bounds, polish_nfev, batch=batch)
        ok = ok or pol["converged"]
    return res, ok, change, spread, x, best, pol


def _checks_pass(move: ArmMove, checks: dict[str, Any], messages: list[str]) -> bool:
    """The simulated verdict: torque limits kept and no diverged scenario (else the reasons
    are appended to ``messages``)."""
    ok = True
    tok, why = _torque_ok(move, checks)
    if not tok:
        messages.append(why)
        ok = False
    div = _diverged_checks(checks)
    if div:
        messages.append(div)
        ok = False
    return ok


def _diverged_checks(checks: dict[str, Any]) -> str | None:
    """A message naming the scenarios whose closed-loop check diverged, or ``None``."""
    bad = [label for label, row in checks.items() if not math.isfinite(row["simulated_rad"])]
    if not bad:
        return None
    first = checks[bad[0]].get("simulated_message", "")
    return (f"the closed-loop check diverged on {', '.join(bad)} ({first}); the plan is not "
            "verified there -- the controller, not the plan, fails (see docs/arm-vibration.md)")


def _polish(cost, vector, x0, bounds, max_nfev, batch=None):
    """Local least-squares refinement of the swarm's best on the modal phasors.

    ``vector(x)`` is the real vector of the modal contributions ``Φ_ik C_k`` (all scenarios);
    the refined point is kept only if it lowers ``cost``. With ``batch`` (see
    :func:`_swarm_and_polish`) the finite-difference Jacobian's columns are evaluated in one
    call (least squares' ``workers=``: the same points, the same differences). Returns
    ``(x, cost, info)``.
    """
    from scipy.optimize import least_squares

    b = np.asarray(bounds, dtype=float)
    c0 = float(cost(x0))
    extra = {}
    if batch is not None:
        def workers(_fun, points):
            X = np.array([np.asarray(p, dtype=float) for p in points])
            return list(batch(X)[1]) if X.size else []

        extra["workers"] = workers
    try:
        sol = least_squares(vector, np.clip(x0, b[:, 0], b[:, 1]), bounds=(b[:, 0], b[:, 1]),
                            x_scale=b[:, 1] - b[:, 0], max_nfev=max_nfev, xtol=1e-12,
                            ftol=1e-12, gtol=1e-12, **extra)
    except (ValueError, np.linalg.LinAlgError) as exc:  # pragma: no cover - defensive
        return x0, c0, {"used": False, "message": str(exc)}
    c1 = float(cost(sol.x))
    used = c1 < c0
    # converged: the local solver stopped on its tolerances at a point no worse than the
    # swarm's (also when that point is the swarm's best itself, e.g. an optimum on the box)
    converged = sol.status > 0 and c1 <= c0 * (1.0 + 1e-6)
    return (sol.x if used else x0), min(c0, c1), {
        "used": bool(used), "converged": bool(converged), "cost_before": c0,
        "cost_after": c1, "nfev": int(sol.nfev), "message": str(sol.message)}


def _lsq_on_simulations(run, x0, bounds, max_nfev):
    """Bounded least squares of ``run(x) -> (vector, worst)`` from ``x0`` (clipped to the box).

    Returns ``(x0, worst at x0, solution or None, worst at the solution)``; no solve (``None``)
    when the start itself is not finite (a diverged simulation)."""
    from scipy.optimize import least_squares

    b = np.asarray(bounds, dtype=float)
    x0 = np.clip(np.asarray(x0, dtype=float), b[:, 0], b[:, 1])
    w0 = run(x0)[1]
    if not math.isfinite(w0):
        return x0, w0, None, w0
    sol = least_squares(lambda x: run(x)[0], x0, bounds=(b[:, 0], b[:, 1]),
                        x_scale=b[:, 1] - b[:, 0], diff_step=1e-5, max_nfev=max_nfev,
                        xtol=1e-10, ftol=1e-10, gtol=1e-12)
    return x0, w0, sol, run(sol.x)[1]


def _refine_by_simulation(move, build, name, x0, bounds, scenarios, max_nfev):
    """Bounded least squares on the *simulated* modal contributions (ideal motor tracking).

    Each evaluation simulates every scenario (true arm perturbed, reference on the nominal
    model) and fits the window's oscillation to the goal modes
    (:func:`simulated_residual` with ``fit_modes=True``). Kept only if the worst simulated
    residual falls. Returns ``(x, worst_simulated, info)``.
    """

    arms = [perturbed_arm(move.arm, stiffness_scale=ks, payload_scale=ps)
            for _, ks, ps in scenarios]
    cache = {}

    def run(x):
        key = tuple(np.round(np.asarray(x, dtype=float), 15))
        if key not in cache:
            plan = _static_plan(move, build(x), name, {})
            rows = [simulated_residual(move, plan, arm=a, controller="ideal-motor",
                                       rtol=1e-10, atol=1e-12, fit_modes=True)
                    for a in arms]
            vec = np.concatenate([np.concatenate([r.info["contributions"].real.ravel(),
                                                  r.info["contributions"].imag.ravel()])
                                  for r in rows])
            cache[key] = (vec, max(r.residual_rad for r in rows))
        return cache[key]

    x0, w0, sol, w1 = _lsq_on_simulations(run, x0, bounds, max_nfev)
    used = w1 < w0
    return (sol.x if used else x0), min(w0, w1), {
        "used": bool(used), "worst_simulated_before_rad": float(w0),
        "worst_simulated_after_rad": float(w1), "nfev": int(sol.nfev),
        "n_simulations": len(cache) * len(arms), "message": str(sol.message),
        "scenarios": [sc[0] for sc in scenarios]}


#: ``refine=`` of the PSO planners (besides ``True``/``False``)
REFINE_MODES = ("auto", "ideal-motor", "closed-loop", "none")

#: controllers whose loop is linear about the plan: ``refine="auto"`` refines on their
#: simulated closed loop (the fractional-power NTSMC laws keep the ideal-motor refinement)
_LINEAR_LOOPS = ("pd-feedforward", "pd-gravity")


def _refine_mode(move, refine, controller) -> str:
    """``"none"``, ``"ideal-motor"`` or ``"closed-loop"`` for the ``refine=`` option.

    ``"auto"``: closed-form links only (URDF simulations are slow); there ``"closed-loop"``
    when the checking controller is a linear motor loop (:data:`_LINEAR_LOOPS`), else
    ``"ideal-motor"``. ``True``: the same choice for any links; ``False``: ``"none"``.
    """
    if refine is False or refine is None:
        return "none"
    if refine is True or refine == "auto":
        if refine == "auto":
            from flexjoint.models.links import Planar2Links, SingleLink

            if not isinstance(move.arm.links, (Planar2Links, SingleLink)):
                return "none"
        ctrl = move.controller if controller is None else controller
        return "closed-loop" if isinstance(ctrl, str) and ctrl in _LINEAR_LOOPS \
            else "ideal-motor"
    if refine not in REFINE_MODES:
        raise InvalidParameterError(
            f"refine must be True, False or one of {', '.join(REFINE_MODES)}, got {refine!r}")
    return str(refine)


def _window_signal(move, plan, arm, controller, n_samples: int = 301) -> np.ndarray:
    """``q − goal`` minus its per-joint mean over ``[duration, duration + settle]`` on a fixed
    grid of ``n_samples`` times, shape ``(n_samples, n)``: the residual oscillation as a
    smooth function of the plan's parameters (per joint, half its peak-to-peak is the
    simulated residual on that grid)."""
    sim = simulated_residual(move, plan, arm=arm, controller=controller, keep_series=True)
    t, q = sim.info["t"], sim.info["q"]
    tw = np.linspace(plan.duration_s, plan.duration_s + move.settle, n_samples)
    dev = np.stack([np.interp(tw, t, q[:, j]) for j in range(q.shape[1])], axis=1) - move.goal
    return dev - dev.mean(axis=0)


def _refine_closed_loop(move, build, name, x0, bounds, corners, max_nfev, controller,
                        factors):
    """Bounded least squares on the *simulated closed loop* (the checking controller).

    The residual vector stacks, per scenario ``s`` of ``corners`` (true arm perturbed,
    reference on the nominal model), the window oscillation of :func:`_window_signal`
    divided by ``r_q,s / f_s``: the quintic's simulated residual on that scenario over the
    target factor (``factors = (nominal, off-nominal)``, default 100 and 10: the issue's
    targets). Minimising it pushes every scenario towards its target at once. Kept only if
    the worst normalised residual falls. Returns ``(x, worst, info)``.
    """
    from flexjoint.errors import SimulationDivergedError

    f_nom, f_off = (check_positive("refine_factors", v) for v in factors)
    arms = [perturbed_arm(move.arm, stiffness_scale=ks, payload_scale=ps)
            for _, ks, ps in corners]
    quintic = plan_quintic(move)
    scale = []
    for (label, ks, ps), a in zip(corners, arms, strict=True):
        try:
            r_q = simulated_residual(move, quintic, arm=a, controller=controller).residual_rad
        except SimulationDivergedError as exc:
            return x0, float("nan"), {
                "used": False, "mode": "closed-loop",
                "message": f"the quintic's closed loop diverged on {label} ({exc}); "
                           "no reference to normalise by, refinement skipped"}
        nominal = ks == 1.0 and ps == 1.0
        scale.append(max(r_q, 1e-15) / (f_nom if nominal else f_off))
    cache: dict[tuple, tuple[np.ndarray, float]] = {}
    size = [None]

    def run(x):
        key = tuple(np.round(np.asarray(x, dtype=float), 15))
        if key not in cache:
            plan = _static_plan(move, build(x), name, {})
            try:
                parts = [_window_signal(move, plan, a, controller) / s
                         for a, s in zip(arms, scale, strict=True)]
                vec = np.concatenate([p.ravel() / math.sqrt(p.size) for p in parts])
                # the worst scenario's residual over its target: per joint half peak-to-peak
                worst = max(float(0.5 * np.ptp(p, axis=0).max()) for p in parts)
            except SimulationDivergedError:
                vec = np.full(size[0] or 1, 1e3)
                worst = math.inf
            if size[0] is None:
                size[0] = vec.size
            cache[key] = (vec, worst)
        return cache[key]

    x0, w0, sol, w1 = _lsq_on_simulations(run, x0, bounds, max_nfev)
    if sol is None:
        return x0, w0, {"used": False, "mode": "closed-loop",
                        "message": "the closed loop diverged at the swarm's plan; "
                                   "refinement skipped"}
    used = w1 < w0
    return (sol.x if used else x0), min(w0, w1), {
        "used": bool(used), "mode": "closed-loop",
        "controller": controller if isinstance(controller, str) else controller.name,
        "worst_normalised_before": float(w0), "worst_normalised_after": float(w1),
        "normalised_by_rad": {c[0]: float(s) for c, s in zip(corners, scale, strict=True)},
        "factors": [f_nom, f_off], "nfev": int(sol.nfev),
        "n_simulations": len(cache) * len(arms) + len(arms), "message": str(sol.message),
        "scenarios": [c[0] for c in corners]}


def _refine(move, build, name, x, bounds, scenarios, corners, refine, refine_nfev,
            controller, factors):
    """Dispatch of the ``refine=`` option: ``(x, info)``."""
    mode = _refine_mode(move, refine, controller)
    if mode == "none":
        return x, {"used": False, "mode": "none"}
    if mode == "ideal-motor":
        x, _w, info = _refine_by_simulation(move, build, name, x, bounds, scenarios,
                                            refine_nfev)
        info["mode"] = "ideal-motor"
        return x, info
    ctrl = move.controller if controller is None else controller
    x, _w, info = _refine_closed_loop(move, build, name, x, bounds, corners, refine_nfev,
                                      ctrl, factors)
    return x, info


def _quintic_notch(move, controller, *, points: int = 41) -> dict[str, Any] | None:
    """The stiffness scale inside ``move.stiffness_band`` (ends excluded) where the quintic's
    simulated closed-loop residual is smallest: a ``points`` grid, then 9 points between the
    grid neighbours of its minimum. ``None`` when the minimum is at an end or at nominal
    (already a corner) or a run diverged. Returns ``{"scale", "residual_rad",
    "n_simulations"}``."""
    from flexjoint.errors import SimulationDivergedError

    lo, hi = move.stiffness_band
    quintic = plan_quintic(move)

    def res(s):
        try:
            return simulated_residual(move, quintic, controller=controller,
                                      arm=perturbed_arm(move.arm, stiffness_scale=float(s))
                                      ).residual_rad
        except SimulationDivergedError:
            return math.nan

    grid = np.linspace(lo, hi, int(points))
    vals = np.array([res(s) for s in grid])
    if not np.all(np.isfinite(vals)):
        return None
    k = int(np.argmin(vals))
    if k in (0, grid.size - 1):
        return None
    fine = np.linspace(grid[k - 1], grid[k + 1], 9)
    fv = np.array([res(s) for s in fine])
    if not np.all(np.isfinite(fv)):
        return None
    j = int(np.argmin(fv))
    scale = float(fine[j])
    if abs(scale - 1.0) < 1e-9:
        return None
    return {"scale": scale, "residual_rad": float(fv[j]),
            "n_simulations": int(grid.size + fine.size)}


def _corners(move) -> list[tuple[str, float, float]]:
    """The simulated verdict's scenarios: nominal, the stiffness band's ends, the payload."""
    lo_s, hi_s = move.stiffness_band
    out = [("nominal", 1.0, 1.0), (f"stiffness x{lo_s:.4g}", lo_s, 1.0),
           (f"stiffness x{hi_s:.4g}", hi_s, 1.0)]
    if move.payload_scale != 1.0:
        out.append((f"payload x{move.payload_scale:.4g}", 1.0, move.payload_scale))
    return out


def _estimate_loop(move, loop, controller):
    """The ``loop=`` of the modal estimate the swarm minimises: ``"auto"`` -> the motor PD
    loop when the plan is checked with ``pd-feedforward`` (its series spring lowers the link
    modes ~5 %: the ideal-motor estimate is off by ~90 % there), else ``None``."""
    if isinstance(loop, str) and loop == "auto":
        ctrl = move.controller if controller is None else controller
        from flexjoint.control.pd_feedforward import MotorPDFeedforward

        if isinstance(ctrl, MotorPDFeedforward):
            return ctrl
        return "pd-feedforward" if isinstance(ctrl, str) and ctrl == "pd-feedforward" else None
    from flexjoint.analysis.arm_vibration import _loop_gains

    _loop_gains(loop, move.arm)          # validates (clear error naming the forms)
    return loop


def _loop_label(loop) -> str:
    if loop is None:
        return "ideal-motor"
    return loop if isinstance(loop, str) else "motor-pd (given gains)"


def _check_refine(move, refine, controller, refine_nfev, refine_factors) -> None:
    """The refinement options, validated before the swarm runs."""
    _refine_mode(move, refine, controller)
    _refine_budget(move, refine, controller, refine_nfev)
    f = np.asarray(refine_factors, dtype=float)
    if f.shape != (2,) or not np.all(np.isfinite(f)) or not np.all(f > 0.0):
        raise InvalidParameterError(
            f"refine_factors must be two positive numbers (nominal, off-nominal target factor "
            f"below the quintic), got {refine_factors!r}")


def _refine_budget(move, refine, controller, refine_nfev) -> int:
    """``refine_nfev`` validated; default 15 (ideal motor) or 30 (closed loop)."""
    if refine_nfev is None:
        return 30 if _refine_mode(move, refine, controller) == "closed-loop" else 15
    return check_int("refine_nfev", refine_nfev, minimum=1)


def _batch_costs(move, arms, plans, modes, loop):
    """``(costs (p,), vectors (p, v))`` of ``plans`` on ``arms`` in one batch
    (:func:`~flexjoint.analysis.arm_vibration.modal_bounds`): the worst modal bound over the
    arms and the concatenated :func:`_contributions` vectors, as the planners' ``cost`` and
    ``vector`` compute them one plan at a time."""
    bounds, contrib = modal_bounds(arms, plans, model=move.arm, modes=modes,
                                   settle=move.settle, loop=loop, contributions=True)
    vecs = []
    for row in contrib:
        parts = []
        for c in row:
            c = np.asarray(c).ravel()
            parts.append(np.concatenate([c.real, c.imag]))
        vecs.append(np.concatenate(parts))
    costs = np.array([max(float(v) for v in b) for b in bounds])
    return costs, (np.array(vecs) if len({v.size for v in vecs}) == 1 else vecs)


def _contributions(arm, plan, model, modes, settle, loop=None):
    est = modal_residual(arm, plan, model=model, method="bound", modes=modes, settle=settle,
                         loop=loop)
    c = np.asarray(est.info["contributions"]).ravel()
    return np.concatenate([c.real, c.imag])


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
                  controller=None, polish: bool = True, polish_nfev: int = 200,
                  refine="auto", refine_nfev: int | None = None,
                  refine_factors=(100.0, 10.0), loop="auto") -> ArmPlan:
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
        Search range of each ε6 [-] (``|ε6| <= 10`` keeps every HOTP monotone).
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
    polish : bool
        Refine the swarm's best by bounded least squares on the modal contributions
        ``Φ_ik C_k`` (kept only if it lowers the modal bound; ``info["polish"]``).
    polish_nfev : int
        Evaluation budget of the refinement.
    refine : {"auto", "ideal-motor", "closed-loop", "none"} or bool
        Then refine by bounded least squares on simulations (``refine_nfev`` evaluations,
        ``(d + 1)`` simulations per scenario each for the Jacobian):

        * ``"ideal-motor"``: on the simulated modal contributions with ideal motor tracking
          (the modal estimate's motion model); removes the estimate's own error (~1 % of the
          quintic's residual) near the optimum.
        * ``"closed-loop"``: on the window oscillation of the simulated closed loop with the
          checking controller (:func:`_refine_closed_loop`), each scenario normalised by the
          quintic's residual over its target factor (``refine_factors``). What the modal
          estimate cannot see -- a motor loop in series with the joint spring lowers the
          link modes (planar2 with ``pd-feedforward``: 2.48 / 10.5 Hz against 2.61 / 10.99
          Hz held) -- it then corrects.
        * ``"auto"`` (default): closed-form links only (URDF simulations are slow);
          ``"closed-loop"`` for the linear motor loops (``pd-feedforward``, ``pd-gravity``),
          ``"ideal-motor"`` otherwise. ``True``: that choice for any links; ``False``:
          ``"none"``.
    refine_nfev : int, optional
        Evaluation budget of that refinement (default 15 ideal motor, 30 closed loop).
    refine_factors : (float, float)
        Target factors below the quintic of the closed-loop refinement: nominal, and every
        off-nominal scenario (default 100 and 10).
    loop : "auto", None, "pd-feedforward", MotorPDFeedforward or (kp, kd)
        The motor loop of the modal estimate the swarm minimises
        (:func:`~flexjoint.analysis.arm_vibration.modal_residual` ``loop=``). ``"auto"``
        (default): the motor PD loop when the plan is checked with ``pd-feedforward`` (in
        that loop the ideal-motor estimate is off by ~90 %: the PD spring in series with the
        joint lowers the link modes), ideal motor tracking (``None``) otherwise.

    Returns
    -------
    ArmPlan
        ``name="hotp-pso"``; ``info``: ``eps6``, ``t_f``, ``modal_residual_rad``,
        ``simulated_residual_rad``, ``pso`` (history...), ``seed``.

    Examples
    --------
    A tiny swarm on the ideal-motor estimate, without the simulated check (the defaults
    search longer and verify by simulation):

    >>> import numpy as np
    >>> import flexjoint as fj
    >>> arm = fj.ElasticJointArm.from_robot("planar2")
    >>> move = fj.ArmMove(arm, np.radians([0, 0]), np.radians([60, -30]), t_f=1.5)
    >>> plan = fj.plan_hotp_pso(move, seed=1, shared_tf=True, n_particles=6, iterations=4,
    ...                         loop=None, verify=False, refine="none")
    >>> plan.name, plan.success, plan.info["modal_residual_rad"] < 1e-4
    ('hotp-pso', True, True)
    >>> round(plan.duration_s, 2)                                     # shared t_f [s]
    1.11
    """
    n_particles, iterations, ftol, lo, hi = _check_planner(move, n_particles, iterations,
                                                           ftol, tf_bounds)
    _check_refine(move, refine, controller, refine_nfev, refine_factors)
    loop = _estimate_loop(move, loop, controller)
    n = move.n_joints
    e_lo, e_hi = (float(v) for v in eps6_bounds)
    moving = [j for j in range(n) if move.goal[j] != move.start[j]]
    if not moving:
        raise InvalidParameterError("the move has start == goal on every joint: nothing to plan")
    nm = len(moving)
    n_tf = 1 if shared_tf else nm
    bounds = [(e_lo, e_hi)] * nm + [(lo, hi)] * n_tf

    def split(x):
        eps = np.zeros(n)
        eps[moving] = x[:nm]
        tfs = np.empty(n)
        tfs[moving] = x[nm] if shared_tf else x[nm:]
        tfs[[j for j in range(n) if j not in moving]] = np.max(tfs[moving])
        return eps, tfs

    def build(x):
        eps, tfs = split(x)
        return [HOTP(float(eps[j]), float(tfs[j]), float(move.start[j]), float(move.goal[j]))
                for j in range(n)]

    def cost(x):
        plan = _static_plan(move, build(x), "hotp-pso", {})
        return modal_residual(move.arm, plan, method="bound", modes=modes,
                              settle=move.settle, loop=loop).residual_rad

    def vector(xx):
        return _contributions(move.arm, _static_plan(move, build(xx), "hotp-pso", {}),
                              move.arm, modes, move.settle, loop)

    def batch(X):
        return _batch_costs(move, [move.arm], [_static_plan(move, build(x), "hotp-pso", {})
                                               for x in X], modes, loop)

    res, ok, change, spread, x, best, pol = _swarm_and_polish(
        cost, vector if polish else None, bounds, n_particles=n_particles,
        iterations=iterations, seed=seed, ftol=ftol, polish_nfev=polish_nfev,
        batch=batch if loop is not None else None)
    nominal = [("nominal", 1.0, 1.0)]
    x, ref_info = _refine(move, build, "hotp-pso", x, bounds, nominal, nominal, refine,
                          _refine_budget(move, refine, controller, refine_nfev), controller,
                          refine_factors)
    eps, tfs = split(x)
    info: dict[str, Any] = {
        "eps6": [float(v) for v in eps], "t_f": [float(v) for v in tfs],
        "shared_tf": bool(shared_tf), "seed": res.seed, "modes": modes,
        "estimate_loop": _loop_label(loop), "modal_bound_rad": best,
        "swarm_bound_rad": float(res.best_cost), "polish": pol,
        "refine": ref_info,
        "pso": {"history": res.history.tolist(), "n_evaluations": res.n_evaluations,
                "n_particles": n_particles, "iterations": iterations,
                "bounds": res.bounds.tolist(), "final_relative_change": change,
                "final_spread": spread}}
    plan = _static_plan(move, build(x), "hotp-pso", info)
    info["modal_residual_rad"] = modal_residual(move.arm, plan, modes=modes,
                                                settle=move.settle, loop=loop).residual_rad
    messages = []
    if not ok:
        messages.append(f"PSO did not converge: over the last quarter of {iterations} "
                        f"iterations the best modal residual fell by {change:.1%} and the swarm "
                        f"still spans {spread:.0%} of the box (and no converged polish); raise "
                        "iterations or n_particles")
    if verify:
        checks = _verify(move, plan, [("nominal", 1.0, 1.0)], controller=controller,
                         loop=loop)
        info["simulated_residual_rad"] = checks["nominal"]["simulated_rad"]
        info["checks"] = checks
        ok = _checks_pass(move, checks, messages) and ok
    plan.success = bool(ok)
    plan.message = "; ".join(messages) if messages else (
        f"converged: modal residual {info['modal_residual_rad']:.3g} rad"
        + (f", simulated {info['simulated_residual_rad']:.3g} rad" if verify else ""))
    return plan


def plan_robust_minmax(move: ArmMove, *, seed=0, shared_tf: bool = False, tf_bounds=None,
                       eps_bounds=(-30.0, 30.0), n_particles: int = 16, iterations: int = 12,
                       ftol: float = 0.05, n_stiffness: int = 3, verify: bool = True,
                       modes: str = "adiabatic", controller=None, polish: bool = True,
                       polish_nfev: int = 60, n_terms: int = 4, refine="auto",
                       refine_nfev: int | None = None,
                       refine_factors=(100.0, 10.0), loop="auto",
                       refine_notch: bool = True) -> ArmPlan:
    """Min over plans of the max modal residual over the move's robustness band (PSO).

    Per joint ``p = quintic − τ³(1−τ)³ Σ_{m<n_terms} ε_m P_m(2τ − 1)``
    (:func:`robust_family_coefficients`) and ``t_f`` (per joint or shared); the cost of a
    plan is the largest modal bound over :func:`band_scenarios`
    (the true arm perturbed, the motor reference computed on the nominal model). The final
    verdict is by simulation on the band's corners (``stiffness_band`` low/high, nominal,
    payload): ``info["checks"]``.

    Parameters are those of :func:`plan_hotp_pso` (``refine``: ``"ideal-motor"`` uses every
    band scenario, ``"closed-loop"`` the verdict's four),
    plus ``eps_bounds`` (range of every
    ``ε_m``), ``n_terms`` (Legendre terms per joint) and ``n_stiffness`` (stiffness samples
    of the band in the cost), and ``refine_notch``: with the closed-loop refinement, also
    refine at the stiffness inside the band where the quintic's own closed-loop residual is
    smallest (:func:`_quintic_notch`, ``info["refine"]["quintic_notch"]``). The target "10×
    below the quintic" is tightest there: planar2 (0°, 0°) → (60°, −30°), pd-feedforward, the
    quintic has a notch at K × 1.12 (3.7e-4 rad against 1.0e-2 at K × 0.8); refined on the
    band's ends only, robust-minmax was 6.5× below it there, with the notch as a fifth corner
    13.8× (docs/arms.md).

    Returns
    -------
    ArmPlan
        ``name="robust-minmax"``; ``info``: ``eps`` (per joint, ``n_terms`` each), ``t_f``,
        ``worst_modal_bound_rad``, ``checks`` (per scenario: simulated and modal residual).

    Examples
    --------
    A tiny search (one joint moving, two stiffness corners, ideal-motor estimate, no
    simulated check); the defaults search longer and verify by simulation:

    >>> import numpy as np
    >>> import flexjoint as fj
    >>> arm = fj.ElasticJointArm.from_robot("planar2")
    >>> move = fj.ArmMove(arm, np.radians([0, 0]), np.radians([60, 0]), t_f=1.5)
    >>> plan = fj.plan_robust_minmax(move, seed=1, shared_tf=True, n_particles=4,
    ...                              iterations=4, n_terms=2, n_stiffness=2, loop=None,
    ...                              verify=False, refine="none")
    >>> plan.success, plan.info["scenarios"]
    (True, ['stiffness x0.8', 'stiffness x1.2', 'payload x1.5'])
    >>> f"{plan.info['worst_modal_bound_rad'] * 1e3:.1f} mrad"        # worst over the band
    '3.1 mrad'
    """
    n_particles, iterations, ftol, lo, hi = _check_planner(move, n_particles, iterations,
                                                           ftol, tf_bounds)
    _check_refine(move, refine, controller, refine_nfev, refine_factors)
    loop = _estimate_loop(move, loop, controller)
    n = move.n_joints
    e_lo, e_hi = (float(v) for v in eps_bounds)
    n_tf = 1 if shared_tf else n
    m = check_int("n_terms", n_terms, minimum=1)
    moving = [j for j in range(n) if move.goal[j] != move.start[j]]
    if not moving:
        raise InvalidParameterError("the move has start == goal on every joint: nothing to plan")
    ne = m * len(moving)
    n_tf = 1 if shared_tf else len(moving)
    bounds = [(e_lo, e_hi)] * ne + [(lo, hi)] * n_tf
    scen = band_scenarios(move, n_stiffness=n_stiffness)
    arms = [perturbed_arm(move.arm, stiffness_scale=ks, payload_scale=ps) for _, ks, ps in scen]

    def split(x):
        eps = np.zeros((n, m))
        eps[moving] = np.asarray(x[:ne]).reshape(len(moving), m)
        tfs = np.empty(n)
        tfs[moving] = x[ne] if shared_tf else np.asarray(x[ne:])
        tfs[[j for j in range(n) if j not in moving]] = np.max(tfs[moving])
        return eps, tfs

    def build(x):
        eps, tfs = split(x)
        return [PolynomialTrajectory(robust_family_coefficients(eps[j]), float(tfs[j]),
                                     float(move.start[j]), float(move.goal[j]))
                for j in range(n)]

    def cost(x):
        plan = _static_plan(move, build(x), "robust-minmax", {})
        return max(modal_residual(a, plan, model=move.arm, method="bound", modes=modes,
                                  settle=move.settle, loop=loop).residual_rad for a in arms)

    def vector(xx):
        plan = _static_plan(move, build(xx), "robust-minmax", {})
        return np.concatenate([_contributions(a, plan, move.arm, modes, move.settle, loop)
                               for a in arms])

    def batch(X):
        return _batch_costs(move, arms, [_static_plan(move, build(x), "robust-minmax", {})
                                         for x in X], modes, loop)

    res, ok, change, spread, x, best, pol = _swarm_and_polish(
        cost, vector if polish else None, bounds, n_particles=n_particles,
        iterations=iterations, seed=seed, ftol=ftol, polish_nfev=polish_nfev,
        batch=batch if loop is not None else None)
    corners = _corners(move)
    notch_info = None
    if refine_notch and _refine_mode(move, refine, controller) == "closed-loop":
        ctrl = move.controller if controller is None else controller
        notch_info = _quintic_notch(move, ctrl)
        if notch_info is not None:
            corners = [*corners, (f"stiffness x{notch_info['scale']:.4g}",
                                  notch_info["scale"], 1.0)]
    x, ref_info = _refine(move, build, "robust-minmax", x, bounds, scen, corners,
                          refine, _refine_budget(move, refine, controller, refine_nfev),
                          controller, refine_factors)
    if notch_info is not None:
        ref_info["quintic_notch"] = notch_info
    eps, tfs = split(x)
    info: dict[str, Any] = {
        "eps": eps.tolist(), "n_terms": m, "t_f": [float(v) for v in tfs],
        "shared_tf": bool(shared_tf), "seed": res.seed,
        "modes": modes, "estimate_loop": _loop_label(loop),
        "scenarios": [s[0] for s in scen],
        "worst_modal_bound_rad": best, "swarm_bound_rad": float(res.best_cost),
        "polish": pol, "refine": ref_info,
        "pso": {"history": res.history.tolist(), "n_evaluations": res.n_evaluations,
                "n_particles": n_particles, "iterations": iterations,
                "bounds": res.bounds.tolist(), "final_relative_change": change,
                "final_spread": spread}}
    plan = _static_plan(move, build(x), "robust-minmax", info)
    messages = []
    if not ok:
        messages.append(f"PSO did not converge: over the last quarter of {iterations} "
                        f"iterations the worst-case modal residual fell by {change:.1%} and the "
                        f"swarm still spans {spread:.0%} of the box (and no converged polish); "
                        "raise iterations or n_particles")
    if verify:
        checks = _verify(move, plan, _corners(move), controller=controller, loop=loop)
        info["checks"] = checks
        info["simulated_residual_rad"] = checks["nominal"]["simulated_rad"]
        info["worst_simulated_residual_rad"] = max(c["simulated_rad"] for c in checks.values())
        ok = _checks_pass(move, checks, messages) and ok
    plan.success = bool(ok)
    plan.message = "; ".join(messages) if messages else (
        f"converged: worst modal bound over the band {best:.3g} rad"
        + (f", worst simulated {info['worst_simulated_residual_rad']:.3g} rad"
           if verify else ""))
    return plan
