"""The claims table: every quantitative statement of the paper beside flexjoint's value.

:func:`build_claims` reads only the summary the builders computed (no simulation), so a
changed rule (say, a link length for the millimetre claims) is re-evaluated instantly.

Verdict rules (one per kind of statement, used for every claim of that kind):

* "at X s" (T1, T3b, T5): reproduced if the measured time is within :data:`AT_TOL_S` of X
  (the paper states no tolerance);
* "within X s" (A2, T2, T3, T6, T7, T11): reproduced if the measured time is <= X;
* millimetre values (A1, T4, T9): "cannot be checked" without a link length
  (``--link-length``), else reproduced within ±50 %;
* a statement whose outcome rests on a rule the paper does not give (S4: the stopping rule)
  "cannot be checked", with the distribution over seeds.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from flexjoint.experiments.reproduction.config import (
    PAPER_EQ58_EPS6,
    PAPER_OPT_EPS6,
    PAPER_OPT_TF_S,
    ReproductionConfig,
)
from flexjoint.experiments.reproduction.data import Claim

__all__ = ["build_claims", "AT_TOL_S", "at_time_verdict"]

#: tolerance of "at X s" statements [s] (the paper states none)
AT_TOL_S = 0.2


def _fmt_s(v) -> str:
    return "not within the horizon" if v is None else f"{v:.3f} s"


def at_time_verdict(measured: float | None, paper_s: float) -> str:
    """Verdict of an "at X s" statement: reproduced within ±:data:`AT_TOL_S`."""
    return ("reproduced" if measured is not None and abs(measured - paper_s) <= AT_TOL_S
            else "differs")


def _within(measured: float | None, limit_s: float) -> bool:
    return measured is not None and measured <= limit_s


def _mm(cfg: ReproductionConfig, rad: float) -> str:
    if cfg.link_length_m is None:
        return f"{rad:.3g} rad ({rad * 1000:.3g} mm per metre of link length)"
    return (f"{rad:.3g} rad = {rad * cfg.link_length_m * 1000:.3g} mm at L = "
            f"{cfg.link_length_m:g} m")


def _mm_verdict(cfg: ReproductionConfig, rad: float, paper_mm: float, *, rtol: float = 0.5):
    if cfg.link_length_m is None:
        need = paper_mm / 1000 / rad if rad > 0 else float("inf")
        return ("cannot be checked",
                "The paper gives millimetres but no link length L; flexjoint measures the "
                f"link angle. The paper's value would need L = {need:.3g} m. Re-run with "
                "--link-length M to convert.")
    mm = rad * cfg.link_length_m * 1000
    ok = abs(mm - paper_mm) <= rtol * paper_mm
    ratio = mm / paper_mm
    how = f"{ratio - 1:+.0%}" if 0.5 <= ratio <= 2 else f"{ratio:.3g}× the paper's value"
    return ("reproduced" if ok else "differs",
            f"{mm:.3g} mm vs {paper_mm:g} mm at the given L = {cfg.link_length_m:g} m "
            f"({how}).")


def _zeros_text(zeros) -> str:
    return " and ".join(f"{z:.6f} s" for z in zeros)


def build_claims(cfg: ReproductionConfig, s: dict[str, Any]) -> list[Claim]:
    """The claims table from the summary ``s`` of a run with settings ``cfg``."""
    c: list[Claim] = []
    pso, hc, tr, ft = s["pso"], s["hotp_vs_cubic"], s["tracking"], s["fixed_time_property"]
    f9, f10 = tr["fig09_track_eta5_ts1"], tr["fig10_track_eta5_ts2"]
    f11, f12 = tr["fig11_track_eta15_ts1"], tr["fig12_track_eta15_ts2"]
    ic = s.get("initial_condition_readings", {}).get("scenarios", {})

    a_pp = pso["amplitude_at_paper_optimum_rad"]
    v, d = _mm_verdict(cfg, a_pp, 0.002)
    c.append(Claim("A1", "Abstract", "HOTP + PSO suppress the vibration amplitude to around "
                   "0.002 mm", "0.002 mm",
                   "at the paper's optimum (2.928 s, 0.0039761): " + _mm(cfg, a_pp)
                   + f"; at flexjoint's PSO optimum (ε6 = {pso['eps6_opt']:.4g}, t_f = "
                   f"{pso['t_f_opt_s']:.4f} s): {pso['amplitude_opt_rad']:.2g} rad (an exact "
                   "zero of the residual, up to rounding)", v,
                   d + f" Move {math.degrees(pso['move_rad']):.3g}° (Case 3; the paper does not "
                   "say which move). Section 4.1 says 0.02 mm for the same optimum (factor 10)."))
    t11 = f11["fixed"]["e1_convergence_time_s"]
    c.append(Claim("A2", "Abstract", "With a large initial value the FJM tracks the optimal "
                   "trajectory within 0 to 1 s", "≤ 1 s",
                   f"|e1| < {cfg.tol_e1_rad:g} rad after {_fmt_s(t11)} (η0 = 15°, T_s = 1 s)",
                   "reproduced" if _within(t11, 1.0) else "differs",
                   "Convergence time = last exit of |e1| from the tolerance band."))
    sp_fx, sp_fn = ft["spread_fixed_s"], ft["spread_finite_s"]
    ok = sp_fx is not None and (sp_fn is None or ft["n_not_converged_finite"] > 0
                                or sp_fx < sp_fn)
    c.append(Claim("A3", "Abstract / §4.2", "The convergence of the fixed-time NTSMC does not "
                   "depend on the initial value (finite-time NTSMC does)", "qualitative",
                   f"over e1(0) = 1-{cfg.sweep_max_deg:g}°: fixed-time convergence times spread "
                   f"{_fmt_s(sp_fx)}, max {_fmt_s(ft['max_t_conv_fixed_s'])} (derived bound "
                   f"{ft['bound_s']:.3f} s, {ft['bound_source'].rsplit('.', 1)[-1]}); "
                   f"finite-time spread {_fmt_s(sp_fn)}, "
                   f"{ft['n_not_converged_finite']} of {len(ft['e1_0_deg'])} not converged "
                   f"within {cfg.t_end_s:g} s",
                   "reproduced" if ok and ft["fixed_within_bound"] else "differs",
                   "Fixed time means bounded by a constant, not constant: the fixed-time "
                   "times still vary with e1(0) but stay below the bound."))
    c3 = s["case3"]
    ok = (c3["hotp_acceleration_at_start_rad_s2"] < 1e-9
          and c3["cubic_acceleration_at_start_rad_s2"] > 1e-3)
    c.append(Claim("S1", "§4.1 Fig. 7", "The HOTP acceleration is continuous; the cubic "
                   "spline's acceleration jumps", "qualitative",
                   f"acceleration step at t = 0: HOTP "
                   f"{c3['hotp_acceleration_at_start_rad_s2']:.2g} rad/s², cubic "
                   f"{c3['cubic_acceleration_at_start_rad_s2']:.3g} rad/s² (= 6Δ/t_f²)",
                   "reproduced" if ok else "differs"))
    mr = s["monotone_eps6_interval"]
    exact = mr["min"] == 0.0 and mr["max"] == 1.0
    c.append(Claim("S2", "§4.1", "0 ≤ ε6 ≤ 1 is the condition for a monotonically increasing "
                   "motor trajectory", "0 ≤ ε6 ≤ 1",
                   f"monotone exactly for {mr['min']:.3g} ≤ ε6 ≤ {mr['max']:.3g} "
                   "(p′(τ) = 3τ²(1−τ)²(10 + ε6(2τ−1)))",
                   "reproduced" if exact else "differs",
                   "The paper presents 0 ≤ ε6 ≤ 1 as the condition; it is sufficient, not "
                   f"necessary: the exact condition is {mr['min']:.3g} ≤ ε6 ≤ {mr['max']:.3g}."))
    ok = (abs(pso["t_f_opt_s"] - PAPER_OPT_TF_S) < 0.01
          and abs(pso["eps6_opt"] - PAPER_OPT_EPS6) < 1e-3)
    zeros = pso["global_minima_t_f_s_at_eps6_0"]
    c.append(Claim("S3", "§4.1 Fig. 8(a)", "PSO finds the optimum t_f = 2.928 s, "
                   "ε6 = 0.0039761", "t_f = 2.928 s, ε6 = 0.0039761",
                   f"t_f = {pso['t_f_opt_s']:.4f} s, ε6 = {pso['eps6_opt']:.4g}, normalised "
                   f"A = {pso['normalised_amplitude_opt']:.2g} (seed {pso['seed']}); at the "
                   f"paper's point A = {pso['normalised_amplitude_at_paper_optimum']:.3g}",
                   "reproduced" if ok else "differs",
                   "The closed form A² = R_q(ωt_f)² + ε6²·R₆(ωt_f)² is zero only where both "
                   "terms vanish: at the isolated points ε6 = 0, t_f ∈ {"
                   + ", ".join(f"{z:.6f}" for z in zeros) + "} s in (0, 5] (R₆ ≠ 0 there), so "
                   "there are two global optima and the paper's point is neither. For the "
                   "paper's ε6 the minimum over t_f is a local minimum, not a zero: t_f = "
                   f"{pso['t_f_local_optimum_at_paper_eps6_s']:.4f} s, A = "
                   f"{pso['normalised_amplitude_at_local_optimum']:.2g} > 0. The paper's "
                   f"eq. 58 uses yet another ε6 = {PAPER_EQ58_EPS6:.4e}."))
    dist = pso.get("iterations_to_converge_over_seeds")
    if dist:
        n = len(dist["seeds"])
        spread = (f"; over {n} seeds ({dist['seeds'][0]}-{dist['seeds'][-1]}): min "
                  f"{dist['min']}, median {dist['median']:g}, max {dist['max']}, "
                  f"{dist['n_at_most_3']} of {n} within 3")
    else:
        spread = ""
    c.append(Claim("S4", "§4.1 Fig. 8(a)", "PSO converges in 3 iterations", "3 iterations",
                   f"{pso['iterations_to_converge']} iterations with seed {pso['seed']}"
                   + spread + f" ({pso['n_particles']} particles; converged = the global best "
                   "stays within 0.01 (ε6) and 0.01 s (t_f) of its final value)",
                   "cannot be checked",
                   "The iteration count depends on a stopping rule the paper does not give "
                   "(and on the seed); the distribution over seeds is shown for flexjoint's "
                   "rule."))
    t2 = s["table2"]
    best_idx = int(np.argmin([r["residual_amplitude_normalized"] for r in t2]))
    c.append(Claim("S5", "§4.1 Fig. 8(b)", "Among the Table 2 parameters, (t_f, ε6) = "
                   "(2.928, 0.0039761) gives the smallest residual vibration",
                   "(2.928, 0.0039761) best",
                   "normalised amplitude A: " + ", ".join(
                       f"({r['t_f_s']:g} s, {r['eps6']:g}): "
                       f"{r['residual_amplitude_normalized']:.3g}" for r in t2),
                   "reproduced" if best_idx == 2 else "differs",
                   "Corrected closed form of eq. 45; the time-domain simulations (linear eq. 17 "
                   "and the nonlinear plant) agree to 1e-9 (summary.json table2). The literal "
                   "eq. 45 gives " + ", ".join(f"{r['eq45_literal_normalized']:.3g}" for r in t2)
                   + " (not an amplitude: > 1 for a unit move)."))
    ratio = hc["ratio_cubic_over_hotp"]
    c.append(Claim("S6", "§4.1 Fig. 8(c)", "Residual vibration: cubic spline about 1.8 mm, "
                   "HOTP only 0.02 mm", "1.8 mm vs 0.02 mm (ratio 90)",
                   f"cubic {hc['cubic_amplitude_rad']:.3g} rad vs HOTP "
                   f"{hc['hotp_amplitude_rad']:.3g} rad (ratio {ratio:.3g}) at t_f = 2.928 s, "
                   f"move {math.degrees(hc['move_rad']):.3g}°",
                   "differs" if abs(ratio - 90) > 0.25 * 90 else "reproduced",
                   f"The ratio does not depend on the link length; flexjoint's is {ratio:.3g}"
                   " vs the paper's 90. " + _mm_verdict(cfg, hc["cubic_amplitude_rad"], 1.8)[1]))
    t9 = f9["fixed"]["e1_convergence_time_s"]
    c.append(Claim("T1", "§4.2 Fig. 9(a)", "η0 = 5°, T_s = 1 s: the fixed-time NTSMC tracks "
                   "the optimal trajectory at 0.5 s", "0.5 s",
                   f"{_fmt_s(t9)} (|e1| < {cfg.tol_e1_rad:g} rad)", at_time_verdict(t9, 0.5),
                   f"Tolerance-dependent: the paper does not state one (±{AT_TOL_S:g} s "
                   "accepted, as for every \"at X s\" statement)."))
    e2t = f9["fixed"]["e2_convergence_time_s"]
    c.append(Claim("T2", "§4.2 Fig. 9(c, d)", "η0 = 5°, T_s = 1 s: e1 and e2 converge to 0 "
                   "within 1 s", "≤ 1 s",
                   f"e1 {_fmt_s(t9)}, e2 {_fmt_s(e2t)} (|e2| < {cfg.tol_e2_rad_s:g} rad/s)",
                   "reproduced" if _within(t9, 1.0) and _within(e2t, 1.0) else "differs"))
    st = f9["fixed"]["s_reaching_time_s"]
    c.append(Claim("T3", "§4.2 Fig. 9(f)", "η0 = 5°, T_s = 1 s: the sliding surface converges "
                   "to 0 within 0.3 s", "≤ 0.3 s",
                   f"|s| < {cfg.tol_s:g} rad/s after {_fmt_s(st)}",
                   "reproduced" if _within(st, 0.3) else "differs",
                   "The reaching law of eq. 54 only guarantees s = 0 by T_s (Lemma 6)."))
    st2 = f10["fixed"]["s_reaching_time_s"]
    st2c = f10["fixed"]["s_reaching_time_coarse_s"]
    c.append(Claim("T3b", "§4.2 Fig. 10(f)", "η0 = 5°, T_s = 2 s: the sliding surface converges "
                   "to 0 at T_e = 0.3 s", "0.3 s",
                   f"|s| < {cfg.tol_s:g} rad/s after {_fmt_s(st2)} "
                   f"(|s| < {10 * cfg.tol_s:g} rad/s after {_fmt_s(st2c)})",
                   at_time_verdict(st2, 0.3),
                   f"Same rule as T1 (±{AT_TOL_S:g} s). T_e does not enter the reaching law of "
                   "eq. 54 (gain π/(2T_sα_s)): the reaching time grows with T_s (longer at "
                   "T_s = 2 s than at 1 s), and nothing in the design ties it to T_e."))
    ra = f9["fixed"]["residual_amplitude_E_after_tf_rad"]
    v, d = _mm_verdict(cfg, ra, 0.5)
    c.append(Claim("T4", "§4.2 Fig. 9(b)", "η0 = 5°: residual vibration amplitude 0.5 mm",
                   "0.5 mm", _mm(cfg, ra) + " (half peak-to-peak of E = η − ϑ after t_f)",
                   v, d))
    plan_r = f9["planned_residual_amplitude_rad"]
    on9 = ic.get("fig09_track_eta5_ts1", {}).get("on_reference")

    def consistent(x):
        return abs(x - plan_r) <= 0.5 * plan_r

    rest_txt = (f"e1(0) = η0 (plant at rest at 0, as in Fig. 9): {ra:.3g} rad (fixed-time), "
                f"{f9['finite']['residual_amplitude_E_after_tf_rad']:.3g} rad (finite-time)")
    on_txt = "" if on9 is None else (
        f"; starting on the reference (e1(0) = 0): {on9['fixed']:.3g} rad (fixed-time), "
        f"{on9['finite']:.3g} rad (finite-time)")
    other = "" if on9 is None else (
        " Under the other reading (starting on the reference) the verdict would be '"
        + ("reproduced" if consistent(on9["fixed"]) else "differs") + f"' ({on9['fixed']:.3g}"
        f" rad, {on9['fixed'] / plan_r:.3g}× the plan's).")
    c.append(Claim("T4b", "§4.2 Fig. 9(b)", "The residual vibration of the FJM remains "
                   "consistent with the optimal trajectory's vibration", "consistent",
                   rest_txt + on_txt + f"; the plan's own residual {plan_r:.3g} rad",
                   "reproduced" if consistent(ra) else "differs",
                   "The verdict depends on the initial-condition reading of η0. For the "
                   f"reading of Figs. 9-12 it is {ra / plan_r:.3g}× the plan's residual: the "
                   "fast catch-up of the motor from e1(0) = η0 excites the undamped link; the "
                   "vibration-optimal plan only helps once the motor is on it." + other))
    t10 = f10["fixed"]["e1_convergence_time_s"]
    c.append(Claim("T5", "§4.2 Fig. 10(a)", "η0 = 5°, T_s = 2 s: tracks the optimal trajectory "
                   "at 1.2 s", "1.2 s", _fmt_s(t10), at_time_verdict(t10, 1.2),
                   f"Same rule as T1 (±{AT_TOL_S:g} s)."))
    e2t10 = f10["fixed"]["e2_convergence_time_s"]
    c.append(Claim("T6", "§4.2 Fig. 10(c, d)", "η0 = 5°, T_s = 2 s: e1, e2 converge within "
                   "2 s", "≤ 2 s",
                   f"e1 {_fmt_s(t10)}, e2 {_fmt_s(e2t10)} (|e2| < {cfg.tol_e2_rad_s:g} rad/s)",
                   "reproduced" if _within(t10, 2.0) and _within(e2t10, 2.0) else "differs"))
    ok = all(_within(r["fixed"]["e1_convergence_time_s"], r["T_s_s"]) for r in (f11, f12))
    c.append(Claim("T7", "§4.2 Figs. 11-12", "η0 = 15°: the fixed-time NTSMC still converges "
                   "within the fixed time T_s", "≤ T_s",
                   f"T_s = 1 s: {_fmt_s(f11['fixed']['e1_convergence_time_s'])}; T_s = 2 s: "
                   f"{_fmt_s(f12['fixed']['e1_convergence_time_s'])}",
                   "reproduced" if ok else "differs"))
    fn11 = f11["finite"]["e1_convergence_time_s"]
    c.append(Claim("T8", "§4.2 Figs. 11-12", "η0 = 15°: the finite-time NTSMC converges only "
                   "within 4 s", "≈ 4 s",
                   f"{_fmt_s(fn11)} (η0 = 5°: "
                   f"{_fmt_s(f9['finite']['e1_convergence_time_s'])})",
                   "reproduced" if fn11 is not None and abs(fn11 - 4.0) <= 1.0 else "differs",
                   "Finite-time gains of eq. 60, smoothed sign ω = 30, integral state 0 at "
                   f"t = 0. Cross-check with {s['integrator_check']['other']}: "
                   f"{_fmt_s(s['integrator_check']['finite']['other_s'][2])}."))
    ra15 = f11["fixed"]["residual_amplitude_E_after_tf_rad"]
    v, d = _mm_verdict(cfg, ra15, 0.05)
    on11 = ic.get("fig11_track_eta15_ts1", {}).get("on_reference")
    trend = f" Ratio η0 = 15° over η0 = 5° (paper 0.1): {ra15 / ra:.3g} for e1(0) = η0 (grows)"
    if on9 is not None and on11 is not None:
        r_on = on11["fixed"] / on9["fixed"]
        trend += (f", {r_on:.3g} starting on the reference ("
                  + ("decreases" if r_on < 1 else "grows") + ")")
    c.append(Claim("T9", "§4.2", "η0 = 15°: the vibration amplitude decreases to 0.05 mm",
                   "0.05 mm",
                   _mm(cfg, ra15) + " for e1(0) = η0" + (
                       "" if on11 is None else
                       f"; {_mm(cfg, on11['fixed'])} starting on the reference"),
                   v, d + trend + ": the trend depends on the initial-condition reading."))
    pk = [(r["fixed"]["peak_abs_tau_first_0p1s_Nm"], r["finite"]["peak_abs_tau_first_0p1s_Nm"])
          for r in (f9, f10, f11, f12)]
    n_ok = sum(a < b for a, b in pk)
    c.append(Claim("T10", "§1 contribution (3)", "The fixed-time NTSMC has smaller initial "
                   "control peaks than the finite-time NTSMC", "qualitative",
                   f"smaller in {n_ok} of {len(pk)} scenarios; peak |τ| in the first 0.1 s, "
                   "fixed vs finite [N·m]: " + "; ".join(f"{a:.3g} vs {b:.3g}" for a, b in pk),
                   "reproduced" if n_ok == len(pk) else "differs",
                   "Scenarios in the order of Figs. 9-12 (η0 = 5°/5°/15°/15°, T_s = 1/2/1/2 s). "
                   "The fixed-time reaching gain π/(2 T_s α_s) grows as T_s shrinks, so the "
                   "peak is larger than the finite-time one at η0 = 15°, T_s = 1 s."))
    ok4 = all(_within(r["fixed"]["e1_within_xi_time_s"], r["T_s_s"])
              for r in (f9, f10, f11, f12))
    big = [(e, t) for e, t in zip(ft["e1_0_deg"], ft["t_within_xi_fixed_s"], strict=True)
           if math.radians(e) > cfg.xi]
    ok_big = all(_within(t, ft["T_s_s"]) for _, t in big)
    worst = max((t for _, t in big if t is not None), default=None)
    c.append(Claim("T11", "§3.3 Theorem 7", "|e1| ≤ ξ for t ≥ T_s (fixed time)", "≤ T_s",
                   ("holds in the four scenarios (trivially: e1(0) = 5°, 15° < ξ = "
                    f"{math.degrees(cfg.xi):.1f}°); sweep with e1(0) > ξ: max time to |e1| ≤ ξ "
                    f"{_fmt_s(worst)} at T_s = {ft['T_s_s']:g} s; derived bound "
                    f"{ft['bounds']['region_bound_s']:.3f} s"),
                   "reproduced" if ok4 and ok_big else "differs",
                   "What the proof gives is the weaker bound T_s + (sliding time outside ξ) = "
                   f"{ft['bounds']['region_bound_s']:.3f} s, because its reaching and sliding "
                   "phases are sequential. That is a gap in the proof, not evidence that T_s "
                   "fails: every measured time is below T_s. ξ = 0.55 also violates the "
                   "paper's own ξ ∈ (0, 1/e) (flexjoint warns: "
                   f"{len(s['doubtful_settings'])} doubtful-setting warning(s) recorded)."))
    c.append(Claim("C1", "§5 Conclusion", "The method reduces the vibration between joint and "
                   "motor trajectory and improves the control precision", "qualitative",
                   "covered by S5, S6, T1-T10; no quantitative statement in the conclusion",
                   "cannot be checked", "No number is given."))
    return c
