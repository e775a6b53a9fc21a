"""Loop gains designed from the arm, with the joint-stiffness interval they are stable over.

:func:`design_gains` answers, for a controller and an arm: over which true joint-stiffness
scales ``s`` (``K_true = s K_model``, the controller keeps ``K_model``) is the loop stable,
and which gains give a requested band?

* ``"pd-feedforward"`` (:class:`~flexjoint.control.pd_feedforward.MotorPDFeedforward`,
  ``K_p = 10 K̂``, ``K_d = 2·0.7·√((K_p + K̂)B̂)``): the loop is linear apart from the links'
  configuration dependence, so stability is decided on its linearisation (the arm + motor PD
  of :func:`flexjoint.analysis.arm_vibration.loop_link_modes`) at ``poses`` points along the
  move, on a geometric grid of scales; the gains are the class's defaults (nothing to tune:
  the interval it gives is reported).
* ``"fixed-time"`` (the paper's NTSMC, ξ = 0.35): its fractional powers have no
  linearisation at zero error, so stability is decided by simulation: the flatness plan of
  the move with the exact feed-forward of the nominal model, tracked by the true arm; a run is
  *stable* when it stays finite, ``|q − goal| < 1 rad`` after the move and the oscillation in
  the second half of the settling window is not larger than 1.5× the first half (+1e-8 rad).
  The stable interval around ``s = 1`` is found by bisection on each side. The design
  chooses the largest settling parameter ``T_s`` of :data:`TS_CANDIDATES` (the slowest,
  gentlest law) whose interval contains the band (``T_e = 0.3 T_s``).

Either way both ends of the requested band are confirmed by simulation of the chosen gains.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flexjoint.errors import InvalidParameterError, check_positive

__all__ = ["GainDesign", "design_gains", "GAIN_CONTROLLERS", "TS_CANDIDATES"]

#: controllers :func:`design_gains` designs for
GAIN_CONTROLLERS = ("pd-feedforward", "fixed-time")

#: settling parameters T_s [s] the fixed-time design tries, slowest first
TS_CANDIDATES = (1.0, 0.5, 0.3, 0.2, 0.1, 0.05)


@dataclass
class GainDesign:
    """Result of :func:`design_gains` (``to_dict()`` is JSON friendly).

    Attributes
    ----------
    controller : str
    gains : dict
        The chosen gains (pd-feedforward: ``kp_Nm_per_rad``, ``kd_Nms_per_rad`` per joint;
        fixed-time: the law's parameters).
    band : (float, float)
        Requested stiffness scales.
    stable_interval : (float, float)
        Stiffness scales around 1 over which the loop was found stable; an end equal to the
        searched range means "at least".
    search_range : (float, float)
    method : str
        How stability was decided.
    resolution : float
        Relative resolution of the interval's ends.
    band_inside : bool
        ``band`` lies inside ``stable_interval``.
    confirmed : dict
        Simulation at both band ends with the chosen gains: ``{"low": {...}, "high": {...}}``
        with ``scale``, ``stable``, ``residual_rad``.
    candidates : list of dict
        The fixed-time design's tries (``T_s``, ``stable_interval``).
    message : str
    """

    controller: str
    gains: dict
    band: tuple
    stable_interval: tuple
    search_range: tuple
    method: str
    resolution: float
    band_inside: bool
    confirmed: dict
    candidates: list = field(default_factory=list)
    message: str = ""

    @property
    def success(self) -> bool:
        return bool(self.band_inside and all(c["stable"] for c in self.confirmed.values()))

    def to_dict(self) -> dict[str, Any]:
        return {"controller": self.controller, "gains": self.gains,
                "band": list(self.band), "stable_interval": list(self.stable_interval),
                "search_range": list(self.search_range), "method": self.method,
                "resolution": self.resolution, "band_inside": self.band_inside,
                "confirmed": self.confirmed, "candidates": self.candidates,
                "success": self.success, "message": self.message}


def _fixed_time(T_s: float):
    from flexjoint.control.fixed_time import FixedTimeNTSMC
    from flexjoint.errors import DoubtfulSettingWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        return FixedTimeNTSMC(xi=0.35, T_s=float(T_s), T_e=0.3 * float(T_s))


def _simulate(move, plan, controller, scale: float) -> dict[str, Any]:
    """One run of the move at stiffness scale ``scale``; stability as in the module doc."""
    from flexjoint.analysis.arm_vibration import perturbed_arm, simulated_residual
    from flexjoint.errors import SimulationDivergedError

    try:
        r = simulated_residual(move, plan, controller=controller,
                               arm=perturbed_arm(move.arm, stiffness_scale=float(scale)),
                               keep_series=True)
    except (SimulationDivergedError, InvalidParameterError, FloatingPointError) as exc:
        return {"scale": float(scale), "stable": False, "residual_rad": None,
                "note": f"{type(exc).__name__}: {str(exc).splitlines()[0]}"}
    t = np.asarray(r.info["t"])
    q = np.asarray(r.info["q"])
    win = t >= plan.duration_s
    dev = q[win] - move.goal
    if dev.size == 0 or not np.all(np.isfinite(dev)):
        return {"scale": float(scale), "stable": False, "residual_rad": None,
                "note": "non-finite state"}
    half = dev.shape[0] // 2
    a1 = float(np.max(np.ptp(dev[:half], axis=0))) / 2.0
    a2 = float(np.max(np.ptp(dev[half:], axis=0))) / 2.0
    stable = bool(np.max(np.abs(dev)) < 1.0 and a2 <= 1.5 * a1 + 1e-8)
    res = float(r.residual_rad)
    return {"scale": float(scale), "stable": stable,
            "residual_rad": res if math.isfinite(res) else None,
            "note": "" if stable else f"growing or large: first/second half amplitude "
                                      f"{a1:.3g} / {a2:.3g} rad"}


def _bisect(stable_at, inside: float, outside: float, steps: int) -> float:
    """The last stable scale between ``inside`` (stable) and ``outside`` (geometric)."""
    if stable_at(outside):
        return outside
    a, b = inside, outside
    for _ in range(steps):
        mid = math.sqrt(a * b)
        if stable_at(mid):
            a = mid
        else:
            b = mid
    return a


def _linear_stable(arm, poses, kp, kd, scale: float) -> bool:
    from flexjoint.analysis.arm_vibration import _loop_state_matrices, perturbed_arm

    true = perturbed_arm(arm, stiffness_scale=float(scale))
    A, _m, _k = _loop_state_matrices(true, poses, kp, kd)
    lam = np.linalg.eigvals(A)
    return bool(np.all(np.isfinite(lam)) and np.all(lam.real < 0.0))


def design_gains(move, controller: str = "pd-feedforward", *, band=(0.8, 1.2),
                 search_range=(0.1, 3.0), poses: int = 9, steps: int = 7) -> GainDesign:
    """Gains of ``controller`` for ``move.arm`` and the stiffness interval they are stable over.

    Parameters
    ----------
    move : ArmMove
        The arm (the controller's model) and the move the loop is checked along.
    controller : {"pd-feedforward", "fixed-time"}
    band : (float, float)
        Stiffness scales the loop must be stable over, ``0 < low <= 1 <= high``.
    search_range : (float, float)
        Scales searched for the interval's ends, ``low < band[0]``, ``high > band[1]``.
    poses : int
        Poses along the move for the linearised check (pd-feedforward), >= 2.
    steps : int
        Bisection steps per side (fixed-time: each a simulation).
    """
    from flexjoint.optimize.arm_planners import plan_flatness

    if controller not in GAIN_CONTROLLERS:
        raise InvalidParameterError(
            f"controller must be one of {', '.join(GAIN_CONTROLLERS)}, got {controller!r}")
    lo, hi = (check_positive("band", v) for v in band)
    if not lo <= 1.0 <= hi:
        raise InvalidParameterError(f"band must be (low, high) with 0 < low <= 1 <= high, got "
                                    f"{tuple(band)}")
    s_lo, s_hi = (check_positive("search_range", v) for v in search_range)
    if not (s_lo < lo and s_hi > hi):
        raise InvalidParameterError(
            f"search_range {tuple(search_range)} must reach beyond the band {tuple(band)}")
    poses = int(poses)
    if poses < 2:
        raise InvalidParameterError(f"poses must be >= 2, got {poses}")
    plan = plan_flatness(move)
    arm = move.arm
    if controller == "pd-feedforward":
        from flexjoint.control.pd_feedforward import MotorPDFeedforward

        pd = MotorPDFeedforward.for_arm(arm)
        kp, kd = np.asarray(pd.kp, dtype=float), np.asarray(pd.kd, dtype=float)
        tau = np.linspace(0.0, 1.0, poses)
        qs = move.start + (move.goal - move.start) * tau[:, None]
        grid = np.geomspace(s_lo, s_hi, 121)
        ok = np.array([_linear_stable(arm, qs, kp, kd, s) for s in grid])
        i1 = int(np.argmin(np.abs(np.log(grid))))
        if not ok[i1]:
            interval = (float("nan"), float("nan"))
        else:
            a = i1
            while a > 0 and ok[a - 1]:
                a -= 1
            b = i1
            while b < grid.size - 1 and ok[b + 1]:
                b += 1
            interval = (float(grid[a]), float(grid[b]))
        resolution = float(grid[1] / grid[0] - 1.0)
        gains = {"kp_Nm_per_rad": kp.tolist(), "kd_Nms_per_rad": kd.tolist(),
                 "stiffness_ratio": 10.0, "zeta": 0.7}
        ctrl = "pd-feedforward"
        method = (f"linearised arm + motor PD at {poses} poses along the move, "
                  f"{grid.size} scales in [{s_lo:g}, {s_hi:g}]")
        candidates: list = []
    else:
        candidates = []
        chosen = None
        for T_s in TS_CANDIDATES:
            law = _fixed_time(T_s)
            cache: dict[float, bool] = {}

            def stable_at(s, law=law, cache=cache):
                if s not in cache:
                    cache[s] = _simulate(move, plan, law, s)["stable"]
                return cache[s]

            if not stable_at(1.0):
                candidates.append({"T_s": T_s, "stable_interval": None})
                continue
            a = (_bisect(stable_at, lo, s_lo, steps) if stable_at(lo)
                 else _bisect(stable_at, 1.0, lo, steps))
            b = (_bisect(stable_at, hi, s_hi, steps) if stable_at(hi)
                 else _bisect(stable_at, 1.0, hi, steps))
            candidates.append({"T_s": T_s, "stable_interval": [a, b]})
            if a <= lo and b >= hi:
                chosen = (T_s, law, (a, b))
                break
        if chosen is None:      # none contains the band: the widest interval found
            best = max((c for c in candidates if c["stable_interval"]),
                       key=lambda c: math.log(c["stable_interval"][1] / c["stable_interval"][0]),
                       default=None)
            T_s = TS_CANDIDATES[0] if best is None else best["T_s"]
            chosen = (T_s, _fixed_time(T_s),
                      (float("nan"), float("nan")) if best is None
                      else tuple(best["stable_interval"]))
        T_s, ctrl, interval = chosen
        gains = {k: v for k, v in ctrl.gains().items()}
        resolution = float(max(lo / s_lo, s_hi / hi, 1.0 / lo, hi) ** (0.5 ** steps) - 1.0)
        method = (f"simulation of the flatness plan (bisection, {steps} steps a side) for "
                  f"T_s in {list(TS_CANDIDATES)}, the largest whose interval holds the band")
    confirmed = {"low": _simulate(move, plan, ctrl, lo), "high": _simulate(move, plan, ctrl, hi)}
    inside = bool(np.all(np.isfinite(interval)) and interval[0] <= lo and interval[1] >= hi)
    ok = inside and all(c["stable"] for c in confirmed.values())
    msg = (f"{controller}: stable over K x [{interval[0]:.3g}, {interval[1]:.3g}]"
           + (f" (searched [{s_lo:g}, {s_hi:g}])") + "; band "
           + f"[{lo:g}, {hi:g}] " + ("inside, confirmed by simulation at both ends" if ok
                                     else "NOT covered"))
    return GainDesign(controller=controller, gains=gains, band=(lo, hi),
                      stable_interval=tuple(float(v) for v in interval),
                      search_range=(s_lo, s_hi), method=method, resolution=resolution,
                      band_inside=inside, confirmed=confirmed, candidates=candidates,
                      message=msg)
