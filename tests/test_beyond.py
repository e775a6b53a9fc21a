"""Beyond the paper (issue 6): flatness planning, input shaping, polynomial families.

Every closed form is checked against an independent numerical integration (scipy
``solve_ivp``, DOP853 at rtol 1e-12) of the plant of eqs. 1-2 or of eq. 17.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flexjoint import JointParams
from flexjoint.analysis.robustness import (
    compensated_plan,
    ideal_torque,
    link_response,
    peak_ideal_torque,
    plan_transform,
    sensitivity_curve,
)
from flexjoint.analysis.vibration import hotp_residual, residual_transform
from flexjoint.errors import InvalidParameterError, InvalidTypeError
from flexjoint.models.plant import dynamics
from flexjoint.trajectories import HOTP, Cubic, quintic
from flexjoint.trajectories.families import (
    family_basis,
    hotp_decomposition,
    quintic_zero_durations,
    zero_residual_plan,
)
from flexjoint.trajectories.flatness import FlatnessTrajectory
from flexjoint.trajectories.shaping import (
    ShapedTrajectory,
    Step,
    ei_shaper,
    make_shaper,
    zv_shaper,
    zvd_shaper,
)

P = JointParams.paper()
W = P.omega
ETA0, ETAF = math.radians(10.0), math.radians(45.0)
DELTA = ETAF - ETA0
TIGHT = {"method": "DOP853", "rtol": 1e-12, "atol": 1e-13}


def _simulated_residual(plan, omega, *, zeta=0.0, extra=0.5):
    """Normalised residual of eq. 17 (optionally damped) by solve_ivp, piecewise between
    the plan's breakpoints (exact for steps: the reference is constant on each piece)."""
    comp = compensated_plan(plan)
    bps = {0.0, comp.t_f}
    if isinstance(comp, ShapedTrajectory):
        bps |= set(comp.breakpoints)
    edges = sorted(bps) + [comp.t_f + extra]
    y = np.array([comp.start, 0.0])
    stepwise = isinstance(comp, ShapedTrajectory) and isinstance(comp.base, Step)
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        if b <= a:
            continue
        if stepwise:
            val = float(comp(0.5 * (a + b)))

            def f(t, x, val=val):
                return [x[1], omega**2 * (val - x[0]) - 2 * zeta * omega * x[1]]
        else:
            def f(t, x):
                return [x[1], omega**2 * (float(comp(t)) - x[0]) - 2 * zeta * omega * x[1]]
        y = solve_ivp(f, (a, b), y, **TIGHT).y[:, -1]
    wd = omega * math.sqrt(1 - zeta**2)
    # amplitude of the (damped) free oscillation about the end, at the last time
    amp = math.hypot(y[0] - comp.end, (y[1] + zeta * omega * (y[0] - comp.end)) / wd)
    return amp / abs(comp.end - comp.start)


# ---------------------------------------------------------------- flatness
def test_flatness_open_loop_nonlinear_plant_has_no_residual():
    tr = FlatnessTrajectory(3.0, ETA0, ETAF, params=P)

    def rhs(t, x):
        return dynamics(t, x, float(tr.feedforward_torque(t)), P)

    sol = solve_ivp(rhs, (0.0, 8.0), [ETA0, 0.0, tr.start, 0.0], dense_output=True, **TIGHT)
    t_after = np.linspace(3.0, 8.0, 101)
    x = sol.sol(t_after)
    residual = np.hypot(x[0] - ETAF, x[1] / W)
    assert np.max(residual) <= 1e-9
    t_in = np.linspace(0.0, 3.0, 61)
    x = sol.sol(t_in)
    np.testing.assert_allclose(x[0], tr.link(t_in), rtol=0, atol=1e-9)
    np.testing.assert_allclose(x[2], tr(t_in), rtol=0, atol=1e-9)


@pytest.mark.parametrize("t_f", [0.7, 1.5, 4.2])
def test_flatness_zero_residual_for_any_duration_eq17(t_f):
    tr = FlatnessTrajectory(t_f, ETA0, ETAF, params=P)
    assert abs(plan_transform(tr, W)) <= 1e-10  # rounding of the p''/β² coefficients
    assert _simulated_residual(tr, W) <= 1e-9


def test_flatness_boundary_conditions_and_derivatives():
    tr = FlatnessTrajectory(2.0, ETA0, ETAF, params=P)
    ends = tr.evaluate(np.array([0.0, 2.0]), 4)
    np.testing.assert_allclose(ends[0], [tr.start, tr.end], rtol=0, atol=1e-14)
    np.testing.assert_allclose(ends[1:3], 0.0, rtol=0, atol=1e-12)  # C² at rest
    assert tr.start == pytest.approx(ETA0 + P.Mgl / P.K * math.sin(ETA0), abs=1e-15)
    # derivatives (incl. the Taylor-series sin η terms) vs central differences
    t = np.linspace(0.2, 1.8, 9)
    ev = tr.evaluate(t, 4)
    h = 1e-4
    for k in range(1, 5):
        fd = (tr.evaluate(t + h, k - 1)[k - 1] - tr.evaluate(t - h, k - 1)[k - 1]) / (2 * h)
        np.testing.assert_allclose(ev[k], fd, rtol=0, atol=1e-5 * 10**k)
    # τ_ff continuous: holding torque at both ends
    tau = tr.feedforward_torque(np.array([-1.0, 0.0, 2.0, 3.0]))
    hold = P.Mgl * np.sin([ETA0, ETA0, ETAF, ETAF])
    np.testing.assert_allclose(tau, hold, rtol=0, atol=1e-10)


def test_flatness_transform_factorises():
    # F_flat(ω) = (1 − ω²/ω₀²) G(ω), G the transform of the link plan (integration by parts)
    tr = FlatnessTrajectory(2.5, ETA0, ETAF, params=P)
    w = W * np.array([0.7, 0.95, 1.0, 1.2])
    g = residual_transform(tr.link.coefficients, w * 2.5)
    np.testing.assert_allclose(plan_transform(tr, w), (1 - (w / W) ** 2) * g, rtol=0,
                               atol=1e-13)


def test_ideal_torque_formula_against_nonlinear_plant():
    # drive the full plant with the ideal torque of a quintic: the link must follow the
    # closed-form eq. 17 response and the motor the eq. 18 command
    tr = quintic(3.0, ETA0, ETAF)

    def rhs(t, x):
        return dynamics(t, x, float(ideal_torque(tr, P, np.array(t))), P)

    x0 = [ETA0, 0.0, ETA0 + P.Mgl / P.K * math.sin(ETA0), 0.0]
    sol = solve_ivp(rhs, (0.0, 3.0), x0, dense_output=True, **TIGHT)
    t = np.linspace(0.0, 3.0, 31)
    eta = link_response(tr, W, t)
    np.testing.assert_allclose(sol.sol(t)[0], eta[0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(sol.sol(t)[2], tr(t) + P.Mgl / P.K * np.sin(eta[0]), rtol=0,
                               atol=1e-9)
    fl = FlatnessTrajectory(3.0, ETA0, ETAF, params=P)
    np.testing.assert_allclose(ideal_torque(fl, P, t), fl.feedforward_torque(t), rtol=0,
                               atol=1e-9)


def test_peak_torque_decreases_with_duration_and_step_is_unbounded():
    peaks = [peak_ideal_torque(FlatnessTrajectory(tf, ETA0, ETAF, params=P), P)
             for tf in (1.0, 2.0, 4.0)]
    assert peaks[0] > peaks[1] > peaks[2] > P.Mgl * math.sin(ETAF) - 1e-9
    assert math.isinf(peak_ideal_torque(ShapedTrajectory(Step(ETA0, ETAF), zv_shaper(W)), P))


# ---------------------------------------------------------------- shaping
BASES = {
    "step": lambda: Step(ETA0, ETAF),
    "quintic": lambda: quintic(1.5, ETA0, ETAF),
    "cubic": lambda: Cubic(1.5, ETA0, ETAF),
}


@pytest.mark.parametrize("base", sorted(BASES))
@pytest.mark.parametrize("name", ["zv", "zvd"])
def test_shaper_zero_residual_at_nominal_frequency(name, base):
    tr = ShapedTrajectory(BASES[base](), make_shaper(name, W))
    assert abs(plan_transform(tr, W)) <= 1e-12
    assert _simulated_residual(tr, W) <= 1e-9


def test_ei_residual_is_vtol_at_nominal_and_shaped_durations():
    ei = ei_shaper(W, vtol=0.05)
    tr = ShapedTrajectory(Step(ETA0, ETAF), ei)
    assert _simulated_residual(tr, W) == pytest.approx(0.05, abs=1e-9)
    half = math.pi / W
    assert zv_shaper(W).duration == pytest.approx(half, abs=1e-15)
    assert zvd_shaper(W).duration == pytest.approx(2 * half, abs=1e-15)
    assert ei.duration == pytest.approx(2 * half, abs=1e-15)
    q = ShapedTrajectory(quintic(1.5, ETA0, ETAF), ei)
    assert q.t_f == pytest.approx(1.5 + 2 * half, abs=1e-12)
    # EI has zero residual at two frequencies bracketing ω, by simulation
    r = math.acos(-(1 - 0.05) / (1 + 0.05)) / math.pi
    for w in (W * r, W * (2 - r)):
        assert _simulated_residual(tr, w) <= 1e-9


def test_zvd_and_ei_have_zero_slope_at_nominal_frequency_zv_does_not():
    h = 1e-3

    def slope(shaper):
        tr = ShapedTrajectory(Step(ETA0, ETAF), shaper)
        return (_simulated_residual(tr, W * (1 + h)) - _simulated_residual(tr, W * (1 - h))) \
            / (2 * h * W)

    def size(shaper):
        tr = ShapedTrajectory(Step(ETA0, ETAF), shaper)
        return _simulated_residual(tr, W * (1 + h))

    # ZVD: |S| = cos²(πω/2ω₀) ~ (πδ/2)²: second-order small, zero slope
    assert size(zvd_shaper(W)) <= 3e-6
    assert abs(slope(zvd_shaper(W))) <= 1e-6
    assert abs(slope(ei_shaper(W))) <= 1e-6
    # ZV: |S| = |cos(πω/2ω₀)| ~ π|δ|/2: first order
    assert size(zv_shaper(W)) == pytest.approx(math.pi / 2 * h, rel=1e-2)


@pytest.mark.parametrize("name", ["zv", "zvd", "ei"])
def test_damped_shapers_against_damped_simulation(name):
    zeta = 0.1
    sh = make_shaper(name, W, zeta)
    assert sum(sh.amplitudes) == pytest.approx(1.0, abs=1e-12)
    expect = 0.05 if name == "ei" else 0.0
    tr = ShapedTrajectory(Step(0.0, 1.0), sh)
    # Singer-Seering V: shaped residual at the end of the shaper over the unshaped step's
    # residual at the end of its own command (t = 0, envelope 1/√(1−ζ²))
    v_sim = _simulated_residual(tr, W, zeta=zeta, extra=0.0)
    assert v_sim * math.sqrt(1 - zeta**2) == pytest.approx(expect, abs=1e-8)
    assert sh.percentage_vibration(W, zeta) == pytest.approx(expect, abs=1e-10)


# ---------------------------------------------------------------- families
def test_family_basis_satisfies_boundary_conditions():
    part, null = family_basis(9)
    P_ = np.polynomial.Polynomial
    for c, target in [(part, 1.0)] + [(n, 0.0) for n in null]:
        p = P_(c)
        assert abs(p(0.0)) < 1e-14 and abs(p(1.0) - target) < 1e-12
        for k in (1, 2):
            assert abs(p.deriv(k)(0.0)) < 1e-12 and abs(p.deriv(k)(1.0)) < 1e-11


@pytest.mark.parametrize("t_f", [1.2, 3.0])
def test_zero_residual_polynomial_vs_simulation(t_f):
    plan = zero_residual_plan(t_f, W, degree=8)
    tr = plan.trajectory(ETA0, ETAF)
    assert plan.residual <= 1e-12
    assert _simulated_residual(tr, W) <= 1e-9
    assert plan.residual_slope > 1e-3  # not robust


def test_robust_polynomial_zero_residual_and_zero_frequency_derivative():
    plan = zero_residual_plan(3.0, W, robust=True)
    assert plan.degree == 9
    tr = plan.trajectory(ETA0, ETAF)
    assert _simulated_residual(tr, W) <= 1e-9
    # dF/dω = 0: finite differences of the complex transform and of simulated amplitudes
    h = 1e-4
    dF = (plan_transform(tr, W * (1 + h)) - plan_transform(tr, W * (1 - h))) / (2 * h * W)
    assert abs(dF) <= 1e-6  # central-difference error O(h²); non-robust slope is ~0.1
    # order of the zero in δ = ω/ω₀ − 1, from simulated amplitudes: 2 (robust) vs 1 (plain)
    plain = zero_residual_plan(3.0, W, degree=7).trajectory(ETA0, ETAF)

    def order(plan_tr):
        r1 = _simulated_residual(plan_tr, W * (1 + 2e-3))
        r2 = _simulated_residual(plan_tr, W * (1 + 1e-3))
        return math.log2(r1 / r2)

    assert order(tr) == pytest.approx(2.0, abs=0.05)
    assert order(plain) == pytest.approx(1.0, abs=0.05)


def test_hotp_eps6_is_perpendicular_to_quintic():
    beta = W * np.linspace(0.3, 5.0, 50)
    rq, r6 = hotp_decomposition(beta)
    rng = np.random.default_rng(0)
    e6 = rng.uniform(-2, 2, 50)
    np.testing.assert_allclose(hotp_residual(e6, beta / W, W), np.hypot(rq, e6 * r6), rtol=0,
                               atol=1e-13)
    # hence at fixed t_f the best eps6 in the paper's [0, 1] is 0 ...
    tf = 3.0
    grid = np.linspace(0, 1, 1001)
    assert grid[np.argmin(hotp_residual(grid, tf, W))] == 0.0
    # ... and zero residual happens only at the quintic's zeros
    zeros = quintic_zero_durations(W, 5.0)
    assert zeros.size == 2
    np.testing.assert_allclose(hotp_residual(0.0, zeros, W), 0.0, rtol=0, atol=1e-12)
    for z in zeros:
        assert _simulated_residual(quintic(z, ETA0, ETAF), W) <= 1e-9


def test_sensitivity_curve_ordering():
    d, r_q = sensitivity_curve(quintic(3.0, ETA0, ETAF), W)
    _, r_zvd = sensitivity_curve(ShapedTrajectory(quintic(3.0, ETA0, ETAF), zvd_shaper(W)), W)
    assert d[0] == pytest.approx(-0.3) and d[-1] == pytest.approx(0.3)
    assert np.all(r_zvd <= r_q + 1e-15)  # |S| <= 1
    i = np.argmin(np.abs(d))
    assert r_zvd[i] <= 1e-12


# ---------------------------------------------------------------- bad inputs
@pytest.mark.parametrize(
    "call, exc, text",
    [
        (lambda: FlatnessTrajectory(-1.0, 0, 1, params=P), InvalidParameterError, "t_f"),
        (lambda: FlatnessTrajectory(1.0, 0, 1, params="paper"), InvalidTypeError, "params"),
        (lambda: zv_shaper(0.0), InvalidParameterError, "omega"),
        (lambda: zvd_shaper(W, 1.0), InvalidParameterError, "zeta"),
        (lambda: ei_shaper(W, vtol=1.5), InvalidParameterError, "vtol"),
        (lambda: make_shaper("zzv", W), InvalidParameterError, "zv, zvd, ei"),
        (lambda: ShapedTrajectory(quintic(1.0), "zv"), InvalidTypeError, "shaper"),
        (lambda: zero_residual_plan(3.0, W, degree=6), InvalidParameterError, ">= 7"),
        (lambda: zero_residual_plan(3.0, W, degree=8, robust=True), InvalidParameterError,
         ">= 9"),
        (lambda: zero_residual_plan(3.0, W, objective="fast"), InvalidParameterError,
         "objective"),
        (lambda: family_basis(20), InvalidParameterError, "<= 12"),
        (lambda: sensitivity_curve(quintic(1.0), W, [-1.5]), InvalidParameterError, "> -1"),
        (lambda: link_response(quintic(1.0), -W, [0.0]), InvalidParameterError, "omega"),
    ],
)
def test_bad_inputs(call, exc, text):
    with pytest.raises(exc, match=text):
        call()


def test_hotp_pso_agrees_with_decomposition():
    from flexjoint.optimize.pso import pso

    tf = 3.0
    res = pso(lambda x: hotp_residual(x[:, 0], tf, W), [(0.0, 1.0)], iterations=30, rng=1)
    assert res.best_position[0] <= 1e-6
    assert res.best_cost == pytest.approx(float(hotp_residual(0.0, tf, W)), abs=1e-15)
    _ = HOTP  # the paper's planner class is what hotp_residual describes


@pytest.mark.slow
def test_flatness_closed_loop_shared_simulator():
    """Closed loop (the paper's fixed-time NTSMC tracking ϑ_d, shared RK4 simulator): the
    link follows η_d and stops without residual; the quintic of the same duration does not."""
    from flexjoint.analysis import metrics
    from flexjoint.simulation import simulate
    from flexjoint.studies.montecarlo import default_controllers

    # the continuous law (sample_time 0): the flatness identity is a continuous-time property
    # (at 2 kHz the zero-order hold leaves O(T_s) link errors, ~6e-6 rad here)
    ctrl = default_controllers()["fixed-time"].with_sample_time(0.0)
    out = {}
    for name, tr in (("flat", FlatnessTrajectory(2.0, ETA0, ETAF, params=P)),
                     ("quintic", quintic(2.0, ETA0, ETAF))):
        r = simulate(P, ctrl, tr, t_span=(0.0, 4.0), dt=1e-3, initial_condition="on_reference")
        out[name] = metrics.residual_vibration(r.t, r.x[:, 0] - r.x[:, 2], 2.0)[1]
        if name == "flat":
            np.testing.assert_allclose(r.x[:, 0], tr.link(r.t), rtol=0, atol=1e-8)
    assert out["flat"] <= 1e-9
    assert out["quintic"] > 1e-3


def test_flatness_through_core_residual_api_is_link_amplitude():
    # H1's residual_vibration scales the transform by the motor move; the flatness plan's
    # protocol transform is rescaled so that the product is the link amplitude of eq. 17
    from flexjoint import residual_vibration

    tr = FlatnessTrajectory(3.0, ETA0, ETAF, params=P)
    perturbed = P.replace(K=132.0)
    rad = residual_vibration(tr, perturbed).rad
    assert rad == pytest.approx(_simulated_residual(tr, perturbed.omega) * DELTA, abs=1e-10)
    assert rad > 1e-3


def test_worst_case_plan_beats_robust_plan_on_its_band():
    from flexjoint.analysis.robustness import worst_case_plan

    band = (0.9 * W, 1.1 * W)
    res = worst_case_plan(3.0, band, iterations=60, rng=3)
    w = np.linspace(*band, 401)
    worst = np.abs(plan_transform(res.trajectory(), w)).max()
    assert worst == pytest.approx(res.worst_residual, rel=1e-2)  # 61-point design grid
    robust = zero_residual_plan(3.0, W, robust=True).trajectory()
    assert worst < 0.8 * np.abs(plan_transform(robust, w)).max()
    assert res.to_dict()["seed"] == 3


@pytest.mark.slow
def test_minimum_duration_is_on_the_torque_limit():
    from flexjoint.analysis.robustness import minimum_duration

    limit = 12.0

    def flat(tf):
        return FlatnessTrajectory(tf, ETA0, ETAF, params=P)

    r = minimum_duration(flat, P, eta0=ETA0, etaf=ETAF, torque_limit=limit, tol=1e-6)
    assert r.peak_torque <= limit
    assert peak_ideal_torque(flat(r.t_f * (1 - 1e-3)), P) > limit  # a bit faster: too much
    with pytest.raises(InvalidParameterError, match="planner"):
        minimum_duration("bang", P, eta0=ETA0, etaf=ETAF, torque_limit=limit)
