"""Issue 15: every corrected statement of the claims table, the errata, README and
docs/beyond.md, recomputed independently (no hard-coded expected strings: the numbers are
computed here and then looked up in the text)."""

from __future__ import annotations

import math
import re
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from flexjoint import HOTP, FixedTimeNTSMC, JointParams, simulate
from flexjoint.errors import DoubtfulSettingWarning
from flexjoint.experiments import reproduction as rp
from flexjoint.experiments.reproduction.pso import STOP_EPS6, STOP_TF_S
from flexjoint.presentation.report import errata_markdown

ROOT = Path(__file__).resolve().parents[1]
P = JointParams.paper()
W = P.omega
PAPER_EPS6 = 0.0039761


@pytest.fixture(scope="module")
def data():
    cfg = rp.ReproductionConfig(quick=True, n_sweep=3, pso_iterations=12, pso_seeds=4)
    return rp.run_reproduction(cfg)


@pytest.fixture(scope="module")
def claims(data):
    return {c.id: c for c in data.claims}


def _errata() -> str:
    return errata_markdown()


# ----------------------------------------------------------------- independent residual
_X, _WQ = np.polynomial.legendre.leggauss(200)
_TAU, _WT = 0.5 * (_X + 1.0), 0.5 * _WQ


def _dp(eps6: float, tau):
    """p'(τ) of the HOTP from eq. 47's coefficients (ε3 = 10 − ε6, ε4 = −15 + 3ε6,
    ε5 = 6 − 3ε6, ε6), differentiated term by term."""
    e3, e4, e5 = 10 - eps6, -15 + 3 * eps6, 6 - 3 * eps6
    return 3 * e3 * tau**2 + 4 * e4 * tau**3 + 5 * e5 * tau**4 + 6 * eps6 * tau**5


def _amplitude(eps6: float, t_f):
    """|F(ωt_f)|, F(β) = ∫₀¹ p'(τ) e^{−iβτ} dτ, by 200-point Gauss-Legendre quadrature
    (independent of the package's closed form)."""
    beta = np.atleast_1d(W * np.asarray(t_f, dtype=float))[:, None]
    f = np.sum(_WT * _dp(eps6, _TAU) * np.exp(-1j * beta * _TAU), axis=1)
    return np.abs(f)


def _rotated_real(t_f: float) -> float:
    """Re(e^{iβ/2} F) of the quintic: changes sign at its zeros."""
    beta = W * t_f
    f = np.sum(_WT * _dp(0.0, _TAU) * np.exp(-1j * beta * _TAU))
    return float((np.exp(0.5j * beta) * f).real)


def _quintic_zeros():
    grid = np.linspace(0.3, 5.0, 2001)
    vals = np.array([_rotated_real(t) for t in grid])
    idx = np.nonzero(np.sign(vals[1:]) * np.sign(vals[:-1]) < 0)[0]
    return [brentq(_rotated_real, grid[i], grid[i + 1], xtol=1e-12) for i in idx]


@pytest.mark.slow
def test_s3_zeros_are_isolated_points_at_eps6_zero(claims):
    zeros = _quintic_zeros()
    assert len(zeros) == 2
    grid = np.linspace(0.3, 5.0, 4001)
    for z in zeros:  # exact zeros of the quintic (ε6 = 0)
        assert _amplitude(0.0, z)[0] < 1e-10
    for eps6 in (PAPER_EPS6, 0.05, 1.0):  # any ε6 > 0: no zero anywhere on (0.3, 5] s
        assert _amplitude(eps6, grid).min() > 1e-6 * eps6
        # A² − A(0)² = ε6²·R₆² > 0 at the quintic's zeros: the ε6 term only adds
        for z in zeros:
            assert _amplitude(eps6, z)[0] ** 2 > _amplitude(0.0, z)[0] ** 2
    # for the paper's ε6 the best t_f near 2.93 s is a local minimum with A > 0
    near = np.linspace(2.5, 3.5, 20001)
    a = _amplitude(PAPER_EPS6, near)
    k = int(np.argmin(a))
    assert 0 < k < near.size - 1 and a[k] > 1e-6
    text = claims["S3"].detail
    for z in zeros:
        assert f"{z:.6f}" in text
    assert "isolated points ε6 = 0" in text and "local minimum, not a zero" in text
    assert f"{a[k]:.2g}" in text
    assert "whole curves" not in text
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert "whole curves" not in readme
    for z in zeros:
        assert f"{z:.6f}" in readme


def test_s2_paper_interval_is_sufficient_not_necessary(claims):
    tau = np.linspace(0.0, 1.0, 2001)
    ok = [e for e in np.arange(-12.0, 12.01, 0.5) if np.all(_dp(e, tau) >= -1e-12)]
    lo, hi = min(ok), max(ok)
    assert (lo, hi) == (-10.0, 10.0)      # the exact condition, wider than [0, 1]
    assert claims["S2"].verdict == "differs"
    assert f"{lo:.3g} ≤ ε6 ≤ {hi:.3g}" in claims["S2"].detail
    assert "sufficient, not necessary" in claims["S2"].detail


def test_s4_distribution_over_seeds_recomputed(data, claims):
    from flexjoint.optimize import optimize_hotp

    cfg = data.config
    dist = data.summary["pso"]["iterations_to_converge_over_seeds"]
    assert dist["seeds"] == [cfg.seed + k for k in range(cfg.pso_seeds)]
    its = []
    for sd in dist["seeds"]:
        h = optimize_hotp(P, n_particles=cfg.pso_particles, iterations=cfg.pso_iterations,
                          rng=sd).pso.best_position_history
        final = h[-1]
        last_far = -1
        for i, (e6, tf) in enumerate(h):
            if abs(e6 - final[0]) > STOP_EPS6 or abs(tf - final[1]) > STOP_TF_S:
                last_far = i
        its.append(last_far + 1)
    assert its == dist["iterations_to_converge"]
    assert its[0] == data.summary["pso"]["iterations_to_converge"]
    c = claims["S4"]
    assert c.verdict == "cannot be checked" and "stopping rule" in c.detail
    assert f"median {np.median(its):g}" in c.flexjoint and f"max {max(its)}" in c.flexjoint


def _settle(t, y, tol):
    above = np.nonzero(np.abs(y) >= tol)[0]
    if above.size and above[-1] + 1 >= t.size:
        return None
    return float(t[above[-1] + 1]) if above.size else float(t[0])


def test_t3b_uses_the_same_rule_as_t1(data, claims):
    cols = data.figures["fig10_track_eta5_ts2"].tables[""]
    st = _settle(cols["t_s"], cols["s_rad_s_fixed"], data.config.tol_s)
    cols9 = data.figures["fig09_track_eta5_ts1"].tables[""]
    t1 = _settle(cols9["t_s"], np.radians(cols9["e1_deg_fixed"]), data.config.tol_e1_rad)
    for t, paper, cid in ((st, 0.3, "T3b"), (t1, 0.5, "T1")):
        expected = "reproduced" if abs(t - paper) <= rp.AT_TOL_S else "differs"
        assert claims[cid].verdict == expected, (cid, t)
        assert f"±{rp.AT_TOL_S:g} s" in claims[cid].detail


def test_t4b_t9_show_both_initial_condition_readings(data, claims):

    cfg = data.config
    eta0, T_s = rp.SCENARIOS["fig09_track_eta5_ts1"]
    ref = HOTP(rp.PAPER_EQ58_EPS6, rp.PAPER_OPT_TF_S, math.radians(eta0),
               math.radians(cfg.eta_f_deg))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        # the reproduction's model: rk4-zoh samples the controller every dt
        ctrl = FixedTimeNTSMC(alpha=cfg.alpha, xi=cfg.xi, T_e=cfg.T_e_s, T_s=T_s,
                              alpha_s=cfg.alpha_s, sample_time=cfg.dt_s)
    # at rest on the reference: ϑ = ϑ̃(0) (e1(0) = 0), the link in static equilibrium
    # Mgl sin η = K (ϑ − η) (eq. 1 at rest)
    th0 = ref.start
    eta = brentq(lambda e: P.Mgl * math.sin(e) - P.K * (th0 - e), th0 - 1.0, th0 + 1.0,
                 xtol=1e-15)
    r = simulate(P, ctrl, ref, t_span=(0.0, cfg.t_end_s), dt=cfg.dt_s, solver="rk4-zoh",
                 x0=np.array([eta, 0.0, th0, 0.0]))
    after = r.t >= rp.PAPER_OPT_TF_S
    amp = 0.5 * float(np.ptp(r.E[after]))
    got = data.summary["initial_condition_readings"]["scenarios"]["fig09_track_eta5_ts1"]
    assert got["on_reference"]["fixed"] == pytest.approx(amp, rel=1e-6)
    rest = data.summary["tracking"]["fig09_track_eta5_ts1"]["fixed"][
        "residual_amplitude_E_after_tf_rad"]
    assert got["rest_at_zero"]["fixed"] == pytest.approx(rest, rel=1e-12)
    assert amp < 0.5 * rest  # the readings really differ
    for cid in ("T4b", "T9"):
        c = claims[cid]
        assert "on the reference" in c.flexjoint and "e1(0) = η0" in c.flexjoint
        assert "depends on the initial-condition reading" in c.detail
    assert f"{amp:.3g} rad" in claims["T4b"].flexjoint
    errata = _errata()
    assert errata.count("depends on the reading") + errata.count(
        "depends on the\n  initial-condition reading") >= 1


def test_one_e2_tolerance_in_claims_and_errata(data, claims):
    tol = data.config.tol_e2_rad_s
    cols = data.figures["fig09_track_eta5_ts1"].tables[""]
    e2 = _settle(cols["t_s"], np.radians(cols["e2_deg_s_fixed"]), tol)
    got = data.summary["tracking"]["fig09_track_eta5_ts1"]["fixed"]["e2_convergence_time_s"]
    assert got == pytest.approx(e2, abs=1e-12)
    for cid in ("T2", "T6"):
        assert f"|e2| < {tol:g} rad/s" in claims[cid].flexjoint
    errata = _errata()
    quoted = {float(x) for x in re.findall(r"(\d(?:\.\d+)?e-\d+) rad/s for \|e2\|", errata)}
    quoted |= {float(x) for x in re.findall(r"\|e2\|[^\n]*?tol (\d(?:\.\d+)?e-\d+) rad/s",
                                            errata)}
    assert quoted == {tol}


def test_errata_t3_surface_gain_values():
    text = _errata()
    for T_s in (1.0, 2.0):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DoubtfulSettingWarning)
            ctrl = FixedTimeNTSMC(alpha=0.6, xi=0.55, T_e=0.3, T_s=T_s, alpha_s=0.1)
        c = math.pi / (2 * (T_s - 0.3) * 0.6)
        assert ctrl.c == pytest.approx(c, rel=1e-14)
        assert f"{c:.4f} s⁻¹ for T_s = {T_s:g}" in text
    assert "1.309" not in text


def test_errata_eq35_t4_balance():
    """Undetermined coefficients for η̈ + ω²η = ω²(ε0 + ... + ε6 (t/t_f)⁶): the t⁴ balance
    contains 30A6 (from d²/dt² of A6 t⁶), so A4 = ε4/t_f⁴ − 30ε6/(ω²t_f⁶)."""
    w, t_f = 1.7, 2.3
    eps = np.array([0.3, 0.0, 0.2, 0.9, -1.1, 0.7, 0.4])
    # unknown A0..A6 of η_p = Σ A_k t^k: ω²A_k + (k+2)(k+1)A_{k+2} = ω² ε_k / t_f^k
    M = np.zeros((7, 7))
    for k in range(7):
        M[k, k] = w**2
        if k + 2 <= 6:
            M[k, k + 2] = (k + 2) * (k + 1)
    A = np.linalg.solve(M, w**2 * eps / t_f ** np.arange(7))
    assert A[4] == pytest.approx(eps[4] / t_f**4 - 30 * eps[6] / (w**2 * t_f**6), rel=1e-12)
    assert A[4] != pytest.approx(eps[4] / t_f**4, rel=1e-3)   # the printed eq. 35
    text = _errata()
    assert "**Eq. 35: the t⁴ balance omits 30A6.**" in text
    assert "Eq. 33 (the ansatz) is fine" in text and "Eqs. 33, 35, 36" not in text


def test_errata_t6_bound_is_what_is_proven_not_a_failure_of_ts():
    text = _errata()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        b = FixedTimeNTSMC(alpha=0.6, xi=0.55, T_e=0.3, T_s=1.0, alpha_s=0.1).time_bounds(1e-3)
    assert f"{b['region_bound_s']:.3f} s" in text and f"{b['convergence_bound_s']:.3f} s" in text
    assert "not evidence that T_s fails" in text
    assert "but are **not T_s**" not in text


def test_beyond_md_first_quintic_zero_torque():
    from flexjoint.analysis.robustness import peak_ideal_torque
    from flexjoint.trajectories.polynomial import quintic

    z = _quintic_zeros()[0]
    tau = peak_ideal_torque(quintic(z, math.radians(10), math.radians(45)), P)
    text = (ROOT / "docs" / "beyond.md").read_text(encoding="utf-8")
    assert f"the first, {z:.3f} s, needs {tau:.3f} N·m" in text


def test_errata_copies_identical():
    docs = (ROOT / "docs" / "paper-errata.md").read_bytes()
    pkg = (ROOT / "src" / "flexjoint" / "data" / "paper-errata.md").read_bytes()
    assert docs == pkg
