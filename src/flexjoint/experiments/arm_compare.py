"""Every arm planner on one move (issue 12): residual vibration nominal and off-nominal,
closed loop and open loop, peak torques, durations, sensitivity curves, MuJoCo cross-check.

Data only (no I/O). :func:`compare_planners` runs each planner of
:data:`flexjoint.optimize.arm_planners.PLANNERS` on an :class:`ArmMove` and judges its plan by
simulation (:func:`flexjoint.analysis.arm_vibration.simulated_residual`):

* closed loop with the move's controller (or ``controller=``), on the nominal arm, with the
  joint stiffness scaled by the band's ends (default −20 % / +20 %) and with the payload
  (last link's mass and inertia) scaled by ``move.payload_scale`` (default +50 %)
  (:func:`flexjoint.analysis.arm_vibration.perturbed_arm`);
* open loop: the nominal feed-forward torque of the plan's motor reference replayed without
  feedback, on the same four plants;
* the sensitivity curve: closed-loop residual vs stiffness scale (default 0.7 .. 1.3);
* the MuJoCo cross-check of the best plan (smallest nominal closed-loop residual): its
  open-loop feed-forward torque replayed in the independent MuJoCo model
  (:mod:`flexjoint.models.mujoco_model`), residual measured there over the same window.

A simulation that diverges (or a planner that raises on bad settings) is recorded, with the
reason, as ``None`` in the tables, never as a number.

The closed loops of one plan (the four cases and the sensitivity curve's other scales) run as
one batch of arms, and each plan's dense band check as another
(:func:`~flexjoint.analysis.arm_vibration.simulated_residuals`: one ``simulate`` call on the
compiled arm backend, every arm with the scalar code of its single run, so the numbers equal
the one-by-one runs bit for bit); the open-loop replays run one by one on the compiled
adaptive arm kernel.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from flexjoint.errors import InvalidParameterError, SimulationDivergedError

__all__ = ["CASES", "QUICK", "case_keys", "result_cases", "case_label", "band_check",
           "BAND_GRID_POINTS",
           "compare_planners", "best_plan_name", "mujoco_replay", "DEFAULT_PLANNERS",
           "comparison_rows", "arm_vibration_summary", "RECORDED_FILES", "recorded_comparison",
           "finite_or_none", "target_verdict"]

#: comparisons recorded with ``flexjoint arm compare`` and shipped with the package (the full
#: runs take minutes: the shaped plans run on the numpy integrator); the report shows them
#: next to a live re-run of the fast planners
#: (``"planar2"``: the fixed-time NTSMC; the others: the stiffness-robust ``pd-feedforward``
#: loop, :class:`~flexjoint.control.pd_feedforward.MotorPDFeedforward`)
RECORDED_FILES = {"planar2": "arm_compare_planar2.json",
                  "planar2-pd-feedforward": "arm_compare_planar2_pd_feedforward.json",
                  "ur5": "arm_compare_ur5.json"}

def _scale_tag(s: float) -> str:
    s = float(s)
    return f"{s:.2f}" if abs(round(s, 2) - s) < 1e-12 else f"{s:g}"


def case_keys(stiffness_band=(0.8, 1.2), payload_scale: float = 1.5) -> tuple[str, ...]:
    """Keys of the four residual cases, named from their actual scales: ``("nominal",
    "stiffness_x0.80", "stiffness_x1.20", "payload_x1.50")`` for the default band."""
    lo, hi = stiffness_band
    return ("nominal", f"stiffness_x{_scale_tag(lo)}", f"stiffness_x{_scale_tag(hi)}",
            f"payload_x{_scale_tag(payload_scale)}")


def result_cases(result: dict[str, Any]) -> tuple[str, ...]:
    """The case keys of a :func:`compare_planners` result (from its move's band/payload)."""
    mv = result.get("move") or {}
    return case_keys(tuple(mv.get("stiffness_band") or (0.8, 1.2)),
                     mv.get("payload_scale") or 1.5)


def case_label(key: str) -> str:
    """A table/legend label of a case key: ``"K ×0.80"``, ``"payload ×1.50"``, ``"nominal"``."""
    if key.startswith("stiffness_x"):
        return "K ×" + key[len("stiffness_x"):]
    if key.startswith("payload_x"):
        return "payload ×" + key[len("payload_x"):]
    return key


#: the case keys of the default band (K × 0.8, × 1.2, payload × 1.5); a result with another
#: band or payload names its cases from its own scales (:func:`result_cases`)
CASES = case_keys()

#: keys of results recorded before the cases were named from their scales (read-compatible)
_LEGACY_CASES = ("nominal", "stiffness_minus20", "stiffness_plus20", "payload_plus50")

#: points of the dense stiffness grid over the band behind any "across the band" claim
BAND_GRID_POINTS = 41

#: what ``flexjoint arm compare --quick`` changes (recorded in its result as ``"quick"``):
#: smaller swarms, iteration and least-squares budgets for the two PSO planners, a coarser
#: dense band grid (so its "across the band" line is labelled as not a band claim) and a
#: 0.1-spaced sensitivity curve; the fixed planners, the four cases, the open loop and the
#: MuJoCo replay are unchanged
QUICK = {
    "planner_options": {
        "hotp-pso": {"n_particles": 12, "iterations": 20, "polish_nfev": 60,
                     "refine_nfev": 10},
        "robust-minmax": {"n_particles": 8, "iterations": 8, "polish_nfev": 20,
                          "refine_nfev": 10},
    },
    "band_points": 11,
    "sensitivity_scales": [0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3],
}

#: planners of ``flexjoint arm compare`` (all of them)
DEFAULT_PLANNERS = ("quintic", "hotp-pso", "zvd-multimode", "ei-multimode",
                    "time-varying-shaping", "flatness", "robust-minmax")


def _case_arms(move) -> dict[str, Any]:
    from flexjoint.analysis.arm_vibration import perturbed_arm

    lo, hi = move.stiffness_band
    keys = case_keys(move.stiffness_band, move.payload_scale)
    return dict(zip(keys, (move.arm, perturbed_arm(move.arm, stiffness_scale=lo),
                           perturbed_arm(move.arm, stiffness_scale=hi),
                           perturbed_arm(move.arm, payload_scale=move.payload_scale)),
                    strict=True))


def _residual(move, plan, arm, controller, **kw) -> tuple[float | None, Any, str]:
    """``(residual or None, ArmResidual or None, note)``."""
    from flexjoint.analysis.arm_vibration import simulated_residual

    try:
        r = simulated_residual(move, plan, controller=controller, arm=arm, **kw)
    except (SimulationDivergedError, InvalidParameterError) as exc:
        return None, None, f"{type(exc).__name__}: {exc}"
    return _judged(r)


def _judged(r) -> tuple[float | None, Any, str]:
    """``(residual or None, r or None, note)`` of one run: an exception (the failed run's
    error) or an ArmResidual whose residual may not be finite."""
    if isinstance(r, Exception):
        return None, None, f"{type(r).__name__}: {r}"
    val = float(r.residual_rad)
    if not math.isfinite(val):
        why = r.message if r.message and r.message != "ok" else "no reason given"
        return None, r, f"the simulation returned a non-finite residual ({why})"
    return val, r, ""


def _residuals(move, plan, arms, controller, **kw) -> list[tuple[float | None, Any, str]]:
    """:func:`_residual` of ``plan`` on each of ``arms`` (closed loops in one batched
    :func:`~flexjoint.analysis.arm_vibration.simulated_residuals` call)."""
    from flexjoint.analysis.arm_vibration import simulated_residuals

    try:
        rs = simulated_residuals(move, plan, list(arms), controller=controller, **kw)
    except InvalidParameterError as exc:
        return [(None, None, f"{type(exc).__name__}: {exc}")] * len(arms)
    return [_judged(r) for r in rs]


def compare_planners(move, *, planners=DEFAULT_PLANNERS, controller: str | None = None,
                     open_loop=True, sensitivity_scales=None, seed: int = 0,
                     planner_options: dict | None = None, mujoco: bool = True,
                     progress=None, sim_options: dict | None = None,
                     band_points: int = BAND_GRID_POINTS) -> dict[str, Any]:
    """Run ``planners`` on ``move`` and judge every plan by simulation.

    Parameters
    ----------
    move : ArmMove
        The move (nominal arm, start, goal, t_f, controller, band, payload scale).
    planners : sequence of str
        Names in :data:`~flexjoint.optimize.arm_planners.PLANNERS`.
    controller : str, optional
        Closed-loop controller (default ``move.controller``): a name of
        :data:`~flexjoint.optimize.arm_problem.CONTROLLERS` (``"pd-feedforward"``: the
        collocated motor PD + nominal feed-forward, stable over the stiffness band;
        ``"fixed-time"`` diverges for a softer arm, reported as ``None`` with the reason) or
        ``"ideal-motor"``.
    open_loop : bool or sequence of str
        Also replay each plan's feed-forward torque without feedback (the compiled adaptive
        arm kernel); a sequence: only for those planners (the others' open-loop entries are
        ``None``, shown as "not run": on UR5 a shaped plan's replay evaluates its 27-impulse
        reference and the inverse dynamics by 5-point stencils in every right-hand side,
        ~35-45 s a case on a loaded 2-core machine).
    sensitivity_scales : array_like, optional
        Stiffness scales of the sensitivity curve (default 0.7..1.3 in 0.05 steps; ``()``:
        none).
    seed : int
        Seed of the PSO planners (recorded).
    planner_options : dict, optional
        ``{planner name: {keyword: value}}`` passed to the planners.
    mujoco : bool
        Cross-check the best plan in MuJoCo (skipped with a note when mujoco is missing).
    progress : callable, optional
        ``progress(text)`` called as each stage starts: ``"<planner>: planning"``,
        ``"<planner>: <case>"`` (closed and open loop), ``"<planner>: sensitivity"``, then
        ``"band check: <planner>"`` and ``"mujoco"`` (the text before the first ``:`` names
        the stage; the CLI's progress bar advances when it changes).
    sim_options : dict, optional
        Extra keywords of every ``simulated_residual`` call (e.g. ``dt=1e-4`` for arms whose
        fastest mode the numpy RK4 does not resolve at 1 ms: UR5's 865 Hz wrist mode).
    band_points : int
        Points of the dense stiffness grid (:func:`band_check`, default 41) run for the
        quintic and every planner that meets the target at the band's ends (``0``: none);
        :func:`target_verdict` then says which planners meet it across the whole band.

    Returns
    -------
    dict
        ``{"move", "controller", "seed", "planners": [row, ...], "sensitivity", "best",
        "mujoco", "band_check"}``; each row has ``name``, ``success``, ``message``,
        ``duration_s``, ``residual_rad`` (the four cases of :func:`case_keys`, closed loop),
        ``open_loop_residual_rad``,
        ``peak_motor_torque_Nm`` (closed loop, nominal), ``open_loop_peak_motor_torque_Nm``,
        ``notes`` and ``wall_s``.
    """
    from flexjoint.optimize.arm_planners import SEEDED, get_planner

    ctrl = move.controller if controller is None else controller
    from flexjoint.control.base import Controller
    from flexjoint.optimize.arm_problem import CONTROLLERS

    if not isinstance(ctrl, Controller) and ctrl not in (*CONTROLLERS, "ideal-motor"):
        raise InvalidParameterError(
            f"controller must be one of {', '.join((*CONTROLLERS, 'ideal-motor'))}, got "
            f"{ctrl!r}; pd-feedforward is the loop that stays stable over the stiffness band")
    so = dict(sim_options or {})
    scales = (np.round(np.arange(0.7, 1.3001, 0.05), 10) if sensitivity_scales is None
              else np.asarray(sensitivity_scales, dtype=float).ravel())
    opts = planner_options or {}
    for name in planners:
        get_planner(name)
    if isinstance(open_loop, (bool, np.bool_)):
        open_set = set(planners) if open_loop else set()
    else:
        open_set = {str(v) for v in open_loop}
        unknown = sorted(open_set - set(planners))
        if unknown:
            raise InvalidParameterError(
                f"open_loop names planners that are not compared: {', '.join(unknown)}; "
                f"choose among {', '.join(planners)} (or pass True / False)")
    arms = _case_arms(move)
    cases = tuple(arms)
    rows: list[dict[str, Any]] = []
    plans: dict[str, Any] = {}
    curves: dict[str, list] = {}
    for name in planners:
        if progress is not None:
            progress(f"{name}: planning")
        t0 = time.perf_counter()
        kw = dict(opts.get(name, {}))
        if name in SEEDED:
            kw.setdefault("seed", seed)
        notes: list[str] = []
        try:
            plan = get_planner(name)(move, **kw)
        except InvalidParameterError as exc:
            rows.append({"name": name, "success": False, "message": str(exc),
                         "duration_s": None, "residual_rad": dict.fromkeys(cases),
                         "open_loop_residual_rad": dict.fromkeys(cases),
                         "peak_motor_torque_Nm": None, "open_loop_peak_motor_torque_Nm": None,
                         "notes": [str(exc)], "wall_s": time.perf_counter() - t0})
            continue
        plans[name] = plan
        closed: dict[str, float | None] = {}
        opened: dict[str, float | None] = {}
        peak = peak_ol = None
        # the closed loops of the four cases and of the sensitivity curve's other scales:
        # one batch of arms (one simulate call)
        known_scales = (1.0, *move.stiffness_band)
        extra = [float(s) for s in scales
                 if not any(abs(k - s) < 1e-9 for k in known_scales)]
        from flexjoint.analysis.arm_vibration import perturbed_arm

        if progress is not None:
            progress(f"{name}: closed loop")
        batch = _residuals(move, plan, [*arms.values(), *(perturbed_arm(
            move.arm, stiffness_scale=s) for s in extra)], ctrl, **so)
        closed_runs = dict(zip(cases, batch[:len(cases)], strict=True))
        extra_runs = dict(zip(extra, batch[len(cases):], strict=True))
        for case, arm in arms.items():
            if progress is not None:
                progress(f"{name}: {case}")
            val, r, note = closed_runs[case]
            closed[case] = val
            if note:
                notes.append(f"closed loop, {case}: {note}")
            if case == "nominal" and r is not None:
                peak = r.info.get("peak_motor_torque_Nm")
            if name in open_set:
                val, r, note = _residual(move, plan, arm, "open-loop", **so)
                opened[case] = val
                if note:
                    notes.append(f"open loop, {case}: {note}")
                if case == "nominal" and r is not None:
                    peak_ol = r.info.get("peak_motor_torque_Nm")
        known = {1.0: closed["nominal"], move.stiffness_band[0]: closed[cases[1]],
                 move.stiffness_band[1]: closed[cases[2]]}
        curve = []
        if progress is not None:
            progress(f"{name}: sensitivity")
        for s in scales:
            hit = next((v for k, v in known.items() if abs(k - s) < 1e-9), "miss")
            if hit == "miss":
                hit = extra_runs[float(s)][0]
            curve.append(hit)
        curves[name] = curve
        rows.append({"name": name, "success": bool(plan.success), "message": plan.message,
                     "duration_s": float(plan.duration_s), "residual_rad": closed,
                     "open_loop_residual_rad": opened if name in open_set else None,
                     "peak_motor_torque_Nm": peak, "open_loop_peak_motor_torque_Nm": peak_ol,
                     "notes": notes, "wall_s": time.perf_counter() - t0,
                     "info": _plain(plan.info)})
    best = best_plan_name(rows)
    out: dict[str, Any] = {
        "move": {"robot": move.arm.name, "start_deg": np.degrees(move.start).tolist(),
                 "goal_deg": np.degrees(move.goal).tolist(), "t_f_s": move.t_f,
                 "settle_s": move.settle, "stiffness_band": list(move.stiffness_band),
                 "payload_scale": move.payload_scale,
                 "torque_limit_Nm": None if move.torque_limit is None
                 else [float(v) for v in move.torque_limit]},
        "controller": ctrl, "seed": int(seed), "planners": rows,
        "sensitivity": {"stiffness_scale": scales.tolist(), "residual_rad": curves},
        "best": best, "mujoco": None, "band_check": None, "version": _version()}
    ends = target_verdict(out)["met_by"] if "quintic" in plans else []
    if band_points and ends:
        out["band_check"] = band_check(move, {k: plans[k] for k in ("quintic", *ends)}, ctrl,
                                       points=band_points, sim_options=so, progress=progress)
    if mujoco and best is not None:
        if progress is not None:
            progress("mujoco")
        out["mujoco"] = mujoco_replay(move, plans[best], sim_options=so)
    return finite_or_none(out)


def finite_or_none(obj):
    """``obj`` with every non-finite float replaced by ``None`` (strict JSON; a diverged
    check is already explained by its message)."""
    if isinstance(obj, dict):
        return {k: finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_or_none(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _version() -> str:
    from flexjoint._version import __version__

    return __version__


def _plain(info: dict) -> dict:
    """The JSON-friendly part of a plan's ``info``."""
    keep = {}
    for k, v in info.items():
        if isinstance(v, (bool, int, float, str, type(None))):
            keep[k] = v
        elif isinstance(v, (list, tuple)) and len(v) <= 64:
            try:
                keep[k] = np.asarray(v, dtype=float).tolist()
            except (TypeError, ValueError):
                continue
        elif isinstance(v, dict) and k == "shaper":
            keep[k] = {kk: vv for kk, vv in v.items() if kk in ("name", "duration_s")}
        elif isinstance(v, np.ndarray) and v.size <= 64:
            keep[k] = v.tolist()
    return keep


def best_plan_name(rows) -> str | None:
    """The successful plan with the smallest nominal closed-loop residual (``None``: none)."""
    ok = [r for r in rows if r["success"] and r["residual_rad"]["nominal"] is not None]
    if not ok:
        return None
    return min(ok, key=lambda r: r["residual_rad"]["nominal"])["name"]


def target_verdict(result: dict[str, Any], *, nominal: float = 100.0,
                   band: float = 10.0) -> dict[str, Any]:
    """The issue's vibration target on a :func:`compare_planners` result.

    A planner meets it when its closed-loop residual is at least ``nominal`` times below the
    quintic's at nominal and at least ``band`` times below at both stiffness-band ends (same
    case, same duration). Returns ``{"nominal", "band", "cases", "factors": {planner: {case:
    quintic / planner}}, "met_by": [planner, ...], "band_grid": ...}`` (a diverged case:
    factor ``None``, not met). ``band_grid`` (``None`` unless the result has a dense
    ``band_check``): ``{"points", "min_factor": {planner: (factor, scale)}, "met_by"}``, the
    planners at least ``band`` times below the quintic at every grid point: the only basis
    for an "across the band" claim.
    """
    cases = result_cases(result)
    rows = {r["name"]: r.get("residual_rad") or {} for r in result["planners"]}
    ok_plans = {r["name"] for r in result["planners"] if r.get("success")}
    q = rows.get("quintic") or {}
    need = {cases[0]: nominal, cases[1]: band, cases[2]: band}
    factors: dict[str, dict[str, float | None]] = {}
    met = []
    for name, res in rows.items():
        if name == "quintic":
            continue
        f = {c: (q[c] / res[c]) if q.get(c) and res.get(c) else None for c in cases}
        factors[name] = f
        if name in ok_plans and all(f[c] is not None and f[c] >= v for c, v in need.items()):
            met.append(name)
    grid = None
    bc = result.get("band_check")
    if bc and bc.get("residual_rad", {}).get("quintic") is not None:
        s = np.asarray(bc["stiffness_scale"], dtype=float)
        qv = np.array([np.nan if v is None else v for v in bc["residual_rad"]["quintic"]])
        mins, grid_met = {}, []
        for name, vals in bc["residual_rad"].items():
            if name == "quintic":
                continue
            v = np.array([np.nan if x is None else x for x in vals])
            fac = qv / v
            if np.all(np.isfinite(fac)):
                k = int(np.argmin(fac))
                mins[name] = (float(fac[k]), float(s[k]))
                if fac[k] >= band and name in met:
                    grid_met.append(name)
            else:
                k = int(np.flatnonzero(~np.isfinite(fac))[0])
                mins[name] = (None, float(s[k]))
        grid = {"points": int(s.size), "min_factor": mins, "met_by": grid_met}
    return {"nominal": nominal, "band": band, "cases": list(cases), "factors": factors,
            "met_by": met, "band_grid": grid}


def band_check(move, plans: dict, controller, *, points: int = BAND_GRID_POINTS,
               sim_options: dict | None = None, progress=None) -> dict[str, Any]:
    """Closed-loop residual of each plan on a dense grid of ``points`` stiffness scales over
    ``move.stiffness_band`` (ends included): what an "across the band" claim must rest on
    (the sensitivity curve's 0.05 steps miss notches between its points)."""
    from flexjoint.analysis.arm_vibration import perturbed_arm

    if int(points) < 2:
        raise InvalidParameterError(f"band_check needs >= 2 points, got {points!r}")
    lo, hi = move.stiffness_band
    scales = np.linspace(lo, hi, int(points))
    out: dict[str, list] = {}
    for name, plan in plans.items():
        if progress is not None:
            progress(f"band check: {name}")
        runs = _residuals(move, plan, [perturbed_arm(move.arm, stiffness_scale=float(s))
                                       for s in scales], controller,
                          **dict(sim_options or {}))
        out[name] = [v for v, _r, _note in runs]
    return {"stiffness_scale": scales.tolist(), "residual_rad": out}


def mujoco_replay(move, plan, *, timestep: float = 2e-4,
                  sim_options: dict | None = None) -> dict[str, Any]:
    """Replay ``plan``'s nominal feed-forward torque in MuJoCo and in flexjoint (open loop).

    The torque is ``τ_ff(t) = B θ̈_d + K(θ_d − q_d) + F_m θ̇_d`` of the plan's motor reference
    (:meth:`ArmMotorReference.torque`), from rest on the reference at ``t = 0``; the residual
    is the largest half peak-to-peak of ``q_i − goal_i`` over ``[duration_s, duration_s +
    settle]`` in both models.

    Returns
    -------
    dict
        ``residual_rad`` (MuJoCo), ``flexjoint_open_loop_residual_rad``,
        ``max_abs_diff_rad`` (largest link-angle difference between the two replays) and
        the settings; ``{"error": ...}`` when mujoco is not installed.
    """
    from flexjoint.analysis.arm_vibration import simulated_residual
    from flexjoint.models.links import MissingDependencyError

    try:
        from flexjoint.models.mujoco_model import build_mujoco_model, replay_torque

        mj = build_mujoco_model(move.arm, timestep=timestep)
    except MissingDependencyError as exc:
        return {"plan": plan.name, "error": str(exc)}
    ref = plan.motor_reference
    if not hasattr(ref, "torque"):
        return {"plan": plan.name, "error": f"the {plan.name} plan has no feed-forward torque"}
    n = move.n_joints
    dur = float(plan.duration_s)
    t1 = dur + move.settle
    t_out = np.arange(0.0, t1 + 0.5e-3, 1e-3)
    th0 = ref.evaluate(np.zeros(()), 1)
    x0 = np.concatenate([np.asarray(plan.link_plan.evaluate(np.zeros(()), 0)[0]), np.zeros(n),
                         th0[0], th0[1]])
    t, xm = replay_torque(mj, x0, lambda tt: ref.torque(np.asarray(tt)), t1, t_out=t_out)
    win = t >= dur - 1e-12
    dev = xm[win, :n] - move.goal
    amp = 0.5 * (dev.max(axis=0) - dev.min(axis=0))
    own = simulated_residual(move, plan, controller="open-loop", keep_series=True,
                             **dict(sim_options or {}))
    q_own = np.asarray(own.info["q"])
    t_own = np.asarray(own.info["t"])
    q_m = np.stack([np.interp(t_own, t, xm[:, j]) for j in range(n)], axis=-1)
    return {"plan": plan.name, "timestep_s": timestep, "residual_rad": float(amp.max()),
            "per_joint_rad": amp.tolist(),
            "flexjoint_open_loop_residual_rad": float(own.residual_rad),
            "max_abs_diff_rad": float(np.abs(q_m - q_own).max())}


def comparison_rows(result: dict[str, Any], *, open_loop: bool = False) -> list[list[str]]:
    """Table rows (strings) of a :func:`compare_planners` result."""
    def g(v):
        return "diverged" if v is None else f"{v:.2g}"

    key = "open_loop_residual_rad" if open_loop else "residual_rad"
    cases = result_cases(result)
    rows = []
    for r in result["planners"]:
        if r.get(key) is None and r.get("duration_s") is not None:
            rows.append([r["name"] + ("" if r["success"] else " (failed)"),
                         f"{r['duration_s']:.3g}", *(["not run"] * len(cases)), "-"])
            continue
        res = r.get(key) or dict.fromkeys(cases)
        pk = r["open_loop_peak_motor_torque_Nm" if open_loop else "peak_motor_torque_Nm"]
        rows.append([r["name"] + ("" if r["success"] else " (failed)"),
                     "-" if r["duration_s"] is None else f"{r['duration_s']:.3g}",
                     *(g(res.get(c)) for c in cases),
                     "-" if pk is None else ", ".join("-" if v is None else f"{v:.3g}"
                                                      for v in pk)])
    return rows


def recorded_comparison(robot: str) -> dict[str, Any] | None:
    """The shipped ``flexjoint arm compare`` result of ``robot`` (``None`` if none shipped)."""
    import json
    from pathlib import Path

    name = RECORDED_FILES.get(robot)
    if name is None:
        return None
    path = Path(__file__).resolve().parent.parent / "data" / name
    if not path.is_file():
        return None
    return _named_cases(finite_or_none(json.loads(path.read_text(encoding="utf-8"))))


def _named_cases(result: dict[str, Any]) -> dict[str, Any]:
    """A result recorded with the legacy case keys (``stiffness_minus20``...) re-keyed by its
    actual scales (:func:`result_cases`)."""
    new = result_cases(result)
    rename = dict(zip(_LEGACY_CASES, new, strict=True))
    for row in result.get("planners", []):
        for key in ("residual_rad", "open_loop_residual_rad"):
            if isinstance(row.get(key), dict):
                row[key] = {rename.get(k, k): v for k, v in row[key].items()}
    return result


def arm_vibration_summary(quick: bool = True) -> dict[str, Any]:
    """The report's "Vibration-free arm motion" data: recorded tables plus a live check.

    ``live``: the quintic and the flatness planner (compiled backends, about a second) on the
    planar2 move (0°, 0°) → (60°, −30°) in 1.5 s, closed loop (fixed-time), the four cases and
    a short sensitivity curve; ``recorded``: the shipped full comparisons (every planner, open
    loop, MuJoCo replay, minimum durations) per robot, ``None`` where none is shipped.
    """
    from flexjoint.models.arm import ElasticJointArm
    from flexjoint.optimize.arm_problem import ArmMove

    arm = ElasticJointArm.from_robot("planar2")
    move = ArmMove(arm, np.zeros(2), np.radians([60.0, -30.0]), t_f=1.5,
                   controller="fixed-time")   # next to the recorded fixed-time table
    scales = (0.8, 1.0, 1.2) if quick else None   # the cases already run: no extra runs
    live = compare_planners(move, planners=("quintic", "flatness"), open_loop=False,
                            sensitivity_scales=scales, mujoco=False)
    for row in live["planners"]:
        row.pop("info", None)
        row.pop("wall_s", None)     # wall-clock: summary.json must be bit-identical per seed
    live.pop("wall_s", None)
    return {"live": live, "recorded": {r: recorded_comparison(r) for r in RECORDED_FILES}}
