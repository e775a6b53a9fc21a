"""Damped ZV/ZVD/EI/two-hump EI/SI shapers: a sweep over ζ ∈ [0, 0.4] and ω (issue 12 item 4).

Every design is checked against an independent evaluation of Singer & Seering's damped
residual ratio, written here with plain complex arithmetic (``cmath``), not the library's
``_vib``: V(ω, ζ) = e^{−ζωt_n} |Σ A_i e^{ζωt_i} e^{iω_d t_i}|, ω_d = ω√(1−ζ²). Derivatives are
central differences of that function; zeros and humps are located by bounded scalar
minimisation. A few designs are also checked by a damped simulation (solve_ivp) and against
Singhose's published curve fit of the damped EI shaper.
"""

from __future__ import annotations

import cmath
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

from flexjoint.errors import InvalidParameterError
from flexjoint.trajectories.shaping import (
    Shaper,
    ei_shaper,
    make_shaper,
    si_shaper,
    two_hump_ei_shaper,
    zv_shaper,
    zvd_shaper,
)

OMEGAS = [0.37, 2 * math.pi * 0.62, 2 * math.pi * 2.0, 2 * math.pi * 7.5, 410.0]
ZETAS = [0.0, 0.05, 0.1, 0.12, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4]


def v_ref(sh: Shaper, w: float, zeta: float) -> float:
    """Independent damped residual ratio of the shaped step at frequency ``w`` [rad/s]."""
    wd = w * math.sqrt(1.0 - zeta * zeta)
    z = sum(a * math.exp(zeta * w * t) * cmath.exp(1j * wd * t)
            for a, t in zip(sh.amplitudes, sh.times, strict=True))
    return math.exp(-zeta * w * sh.times[-1]) * abs(z)


def dv_ref(sh: Shaper, w: float, zeta: float, h: float = 1e-5) -> float:
    """ω·dV/dω (dimensionless) by a central difference of :func:`v_ref`."""
    return (v_ref(sh, w * (1 + h), zeta) - v_ref(sh, w * (1 - h), zeta)) / (2 * h)


def v_grid(sh: Shaper, w, zeta) -> np.ndarray:
    return np.array([v_ref(sh, float(x), zeta) for x in w])


def local_min(sh, zeta, lo, hi):
    r = minimize_scalar(lambda x: v_ref(sh, x, zeta), bounds=(lo, hi), method="bounded",
                        options={"xatol": 1e-12 * hi})
    return r.x, r.fun


def local_max(sh, zeta, lo, hi):
    r = minimize_scalar(lambda x: -v_ref(sh, x, zeta), bounds=(lo, hi), method="bounded",
                        options={"xatol": 1e-12 * hi})
    return r.x, -r.fun


def check_impulses(sh: Shaper, omega: float, zeta: float):
    a, t = np.asarray(sh.amplitudes), np.asarray(sh.times)
    assert a.sum() == pytest.approx(1.0, abs=1e-12)
    assert np.all(a > 0), a
    assert t[0] == 0.0 and np.all(np.diff(t) > 0), t
    assert sh.omega == omega and sh.zeta == zeta
    assert np.all(np.isfinite(a)) and np.all(np.isfinite(t))


def bracketing_minima(sh, omega, zeta, grid_hi=8.0, exclude=0.0):
    """The local minima of V nearest below and above ``omega`` (grid, then refined), ignoring
    those within ``exclude·omega`` of ``omega``."""
    w = np.linspace(0.2, grid_hi, 4000) * omega
    v = v_grid(sh, w, zeta)
    interior = np.flatnonzero((v[1:-1] < v[:-2]) & (v[1:-1] <= v[2:])) + 1
    below = [i for i in interior if w[i] < omega * (1 - exclude)]
    above = [i for i in interior if w[i] > omega * (1 + exclude)]
    assert below and above, "no minima bracketing the design frequency"
    i, j = below[-1], above[0]
    lo = local_min(sh, zeta, w[i - 1], w[i + 1])
    hi = local_min(sh, zeta, w[j - 1], w[j + 1])
    return lo, hi


# ---------------------------------------------------------------- ZV / ZVD
@pytest.mark.parametrize("omega", OMEGAS)
@pytest.mark.parametrize("zeta", ZETAS)
def test_zv_zvd_zero_and_zero_slope(omega, zeta):
    zv, zvd = zv_shaper(omega, zeta), zvd_shaper(omega, zeta)
    for sh in (zv, zvd):
        check_impulses(sh, omega, zeta)
        assert v_ref(sh, omega, zeta) <= 1e-12
    # V is |.| of a smooth complex function: near a zero it grows like |δ| (ZV, ≈ π|δ|/2) or
    # like δ² when the derivative vanishes too (ZVD), δ = relative frequency error
    h = 1e-4
    for d in (h, -h):
        assert v_ref(zvd, omega * (1 + d), zeta) <= 10 * h * h
        assert v_ref(zv, omega * (1 + d), zeta) >= 0.5 * h


# ---------------------------------------------------------------- EI
@pytest.mark.parametrize("omega", OMEGAS)
@pytest.mark.parametrize("zeta", ZETAS)
@pytest.mark.parametrize("vtol", [0.01, 0.05, 0.2])
def test_ei_hump_at_design_point_and_two_zeros(omega, zeta, vtol):
    sh = ei_shaper(omega, zeta, vtol=vtol)
    check_impulses(sh, omega, zeta)
    assert len(sh.amplitudes) == 3
    assert v_ref(sh, omega, zeta) == pytest.approx(vtol, abs=1e-10)
    assert abs(dv_ref(sh, omega, zeta)) <= 1e-7
    (w_lo, v_lo), (w_hi, v_hi) = bracketing_minima(sh, omega, zeta)
    assert v_lo <= 1e-7 and v_hi <= 1e-7            # true zeros, not just minima
    # the hump at omega is the largest residual between the two zeros
    w = np.linspace(w_lo, w_hi, 1501)
    assert v_grid(sh, w, zeta).max() <= vtol * (1 + 1e-9)


@pytest.mark.parametrize("omega", [2 * math.pi * 2.0, 2 * math.pi * 7.5])
def test_ei_issue_cases_zeta_005(omega):
    sh = ei_shaper(omega, 0.05)
    assert v_ref(sh, omega, 0.05) == pytest.approx(0.05, abs=1e-12)


def test_ei_issue_case_low_frequency_zeta_02():
    omega = 2 * math.pi * 0.62
    sh = ei_shaper(omega, 0.2)
    assert v_ref(sh, omega, 0.2) == pytest.approx(0.05, abs=1e-12)
    assert abs(dv_ref(sh, omega, 0.2)) <= 1e-7


@pytest.mark.parametrize(("zeta", "vtol"), [(0.1, 0.05), (0.2, 0.05), (0.1, 0.1), (0.3, 0.1)])
def test_ei_against_singhose_curve_fit(zeta, vtol):
    # Singhose et al. (1996) / Vaughan, Yano & Singhose (2008) fit of the damped EI
    # amplitudes (valid for ζ <= 0.3, V <= 0.15; fit accuracy about 1e-2)
    v, z = vtol, zeta
    a1 = (0.24968 + 0.24961 * v + 0.80008 * z + 1.23328 * v * z + 0.49599 * z**2
          + 3.17316 * v * z**2)
    a3 = (0.25149 + 0.21474 * v - 0.83249 * z + 1.41498 * v * z + 0.85181 * z**2
          - 4.90094 * v * z**2)
    sh = ei_shaper(5.0, zeta, vtol=vtol)
    assert sh.amplitudes[0] == pytest.approx(a1, abs=1e-2)
    assert sh.amplitudes[2] == pytest.approx(a3, abs=1e-2)


def test_designs_scale_with_frequency():
    for make in (ei_shaper, two_hump_ei_shaper):
        a, b = make(1.0, 0.3), make(123.4, 0.3)
        assert a.amplitudes == b.amplitudes
        np.testing.assert_allclose(np.asarray(b.times) * 123.4, a.times, rtol=1e-14)


# ---------------------------------------------------------------- two-hump EI
@pytest.mark.parametrize("omega", OMEGAS)
@pytest.mark.parametrize(("zeta", "vtol"), [(z, 0.05) for z in ZETAS]
                         + [(z, v) for z in (0.0, 0.1, 0.2) for v in (0.01, 0.2)])
def test_two_hump_ei(omega, zeta, vtol):
    sh = two_hump_ei_shaper(omega, zeta, vtol=vtol)
    check_impulses(sh, omega, zeta)
    assert len(sh.amplitudes) == 4
    assert v_ref(sh, omega, zeta) <= 1e-11           # zero at the design frequency
    (w_lo, v_lo), (w_hi, v_hi) = bracketing_minima(sh, omega, zeta, grid_hi=12.0,
                                                   exclude=0.02)
    assert v_lo <= 1e-7 and v_hi <= 1e-7
    # one hump of height vtol on each side, the largest residual between the outer zeros
    (w1, h1), (w2, h2) = local_max(sh, zeta, w_lo, omega), local_max(sh, zeta, omega, w_hi)
    assert h1 == pytest.approx(vtol, abs=1e-9) and h2 == pytest.approx(vtol, abs=1e-9)
    assert abs(dv_ref(sh, w1, zeta)) <= 1e-6 and abs(dv_ref(sh, w2, zeta)) <= 1e-6
    w = np.linspace(w_lo, w_hi, 1501)
    assert v_grid(sh, w, zeta).max() <= vtol * (1 + 1e-9)


def test_two_hump_ei_undamped_closed_form():
    # Singhose et al. (1997): symmetric amplitudes, times 0, T/2, T, 3T/2
    sh = two_hump_ei_shaper(2.0, vtol=0.05)
    np.testing.assert_allclose(sh.times, np.array([0, 1, 2, 3]) * math.pi / 2.0, rtol=1e-15)
    a = sh.amplitudes
    assert a[0] == pytest.approx(a[3], abs=1e-15) and a[1] == pytest.approx(a[2], abs=1e-15)
    assert a[0] == pytest.approx(0.15980, abs=1e-5)


def test_two_hump_ei_reports_end_of_design_branch():
    with pytest.raises(InvalidParameterError, match=r"zeta=0\.5.*si_shaper"):
        two_hump_ei_shaper(3.0, 0.5, vtol=0.2)


# ---------------------------------------------------------------- specified insensitivity
@pytest.mark.parametrize("zeta", [0.0, 0.1, 0.25, 0.4])
@pytest.mark.parametrize("band", [(0.9, 1.1), (0.7, 1.4)])
@pytest.mark.parametrize("omega", [2 * math.pi * 0.62, 2 * math.pi * 7.5])
def test_si_meets_tolerance_over_band(zeta, band, omega):
    lo, hi = band[0] * omega, band[1] * omega
    sh = si_shaper((lo, hi), zeta, vtol=0.05)
    check_impulses(sh, sh.omega, zeta)
    assert sh.band == (lo, hi) and sh.omega == pytest.approx(0.5 * (lo + hi))
    w = np.linspace(lo, hi, 3001)
    assert v_grid(sh, w, zeta).max() <= 0.05 * (1 + 1e-9)


def test_si_is_not_longer_than_ei_on_the_ei_band():
    # the EI shaper has V <= 5 % on [ω_lo, ω_hi] between its zeros; the SI design for that band
    # must be no longer (to its time grid step, 1/16 of a period at the band's top)
    omega = 3.0
    ei = ei_shaper(omega, vtol=0.05)
    (w_lo, _), (w_hi, _) = bracketing_minima(ei, omega, 0.0)
    si = si_shaper((w_lo, w_hi), vtol=0.05)
    assert si.duration <= ei.duration + math.pi / w_hi / 8 + 1e-12
    # and a wider band needs a longer shaper
    assert si_shaper((0.6 * omega, 1.4 * omega)).duration > si.duration


def test_make_shaper_names():
    assert make_shaper("ei2", 2.0).name == "ei2"
    si = make_shaper("si", 2.0, 0.1)
    assert si.name == "si" and si.band == pytest.approx((1.6, 2.4))
    assert si.to_dict()["band_rad_s"] == pytest.approx([1.6, 2.4])
    assert "band_rad_s" not in zv_shaper(2.0).to_dict()


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: si_shaper((2.0, 1.0)), "omega_lo < omega_hi"),
        (lambda: si_shaper((1.0, 50.0)), "at most 20x wide"),
        (lambda: si_shaper(3.0), "pair"),
        (lambda: si_shaper((0.0, 1.0)), "omega_lo"),
        (lambda: si_shaper((1.0, 2.0), vtol=0.0), "vtol"),
        (lambda: two_hump_ei_shaper(1.0, vtol=1.0), "vtol"),
        (lambda: two_hump_ei_shaper(1.0, -0.1), "zeta"),
    ],
)
def test_bad_input(call, match):
    with pytest.raises(InvalidParameterError, match=match):
        call()


# ---------------------------------------------------------------- damped simulation
def simulated_v(sh: Shaper, omega: float, zeta: float) -> float:
    """Residual of ẍ = ω²(r − x) − 2ζωẋ under the shaped unit step, by solve_ivp, at t_n,
    relative to the unshaped step's residual at t = 0 (amplitude 1/√(1−ζ²))."""
    y = np.zeros(2)
    level = 0.0
    times = list(sh.times)
    for k, a in enumerate(sh.amplitudes):
        level += a
        if k + 1 == len(times):
            break

        def f(_t, x, r=level):
            return [x[1], omega**2 * (r - x[0]) - 2 * zeta * omega * x[1]]

        y = solve_ivp(f, (times[k], times[k + 1]), y, method="DOP853", rtol=1e-12,
                      atol=1e-14).y[:, -1]
    wd = omega * math.sqrt(1 - zeta**2)
    amp = math.hypot(y[0] - 1.0, (y[1] + zeta * omega * (y[0] - 1.0)) / wd)
    return amp * math.sqrt(1 - zeta**2)


@pytest.mark.parametrize("name", ["ei", "ei2", "si"])
@pytest.mark.parametrize("zeta", [0.2, 0.4])
def test_damped_simulation_agrees(name, zeta):
    omega = 2 * math.pi * 0.62
    sh = make_shaper(name, omega, zeta)
    expect = {"ei": 0.05, "ei2": 0.0}.get(name, v_ref(sh, omega, zeta))
    assert simulated_v(sh, omega, zeta) == pytest.approx(expect, abs=1e-8)
