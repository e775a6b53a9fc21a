"""Robustness of motor plans to model error; ideal torque; optimisation beyond the paper.

Everything here works in the paper's linear link model (eq. 17 with the gravity
compensation of eq. 18): the *compensated* motor plan ``ϑ̃(t)`` drives
``η̈ = ω²(ϑ̃ − η)``. For a plan with normalised residual transform
``F(ω) = (1/Δ) ∫ ϑ̃'(t) e^{−iωt} dt`` the link oscillates after the plan with amplitude
``|Δ|·|F(ω)|`` (``Δ = end − start``). A frequency error (K or J_l wrong by a few percent)
changes ω but not the plan, so the *sensitivity curve* of a plan is ``|F((1+δ)ω₀)|``.

Exact closed forms are used for every planner of this package (polynomial, step, shaped,
flatness): the link response to a polynomial ``ϑ̃`` on ``[0, t_f]`` is
``η = Σ_k (−1)^k ϑ̃^{(2k)}/ω^{2k} + A cos ωt + B sin ωt`` (finite sum), shaped plans are
superpositions of delayed copies, and after the plan the link oscillates freely.

The exact *ideal* motor torque that realises a plan in the nominal nonlinear plant (motor
following ``ϑ = ϑ̃ + (Mgl/K) sin η`` exactly, eq. 18) is

    τ = J_m ϑ̈ + K(ϑ − η),   ϑ̈ = ϑ̃̈ + (Mgl/K)(η̈ cos η − η̇² sin η),

which for the flatness plan equals its feed-forward torque ``τ_ff``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from flexjoint.errors import (
    InvalidParameterError,
    InvalidTypeError,
    check_array,
    check_bounds,
    check_in_range,
    check_positive,
    check_real,
)
from flexjoint.models.params import JointParams
from flexjoint.trajectories.base import Trajectory
from flexjoint.trajectories.flatness import FlatnessTrajectory
from flexjoint.trajectories.polynomial import PolynomialTrajectory
from flexjoint.trajectories.shaping import ShapedTrajectory, Step, base_transform

__all__ = [
    "plan_transform",
    "sensitivity_curve",
    "link_response",
    "ideal_torque",
    "peak_ideal_torque",
    "compensated_plan",
    "worst_case_plan",
    "WorstCasePlan",
    "minimum_duration",
    "MinimumDuration",
]


def compensated_plan(plan: Trajectory) -> Trajectory:
    """The input ``ϑ̃`` of eq. 17 for a motor plan (``plan.compensated`` for flatness)."""
    if isinstance(plan, FlatnessTrajectory):
        return plan.compensated
    return plan


def plan_transform(plan: Trajectory, omega) -> np.ndarray:
    """Complex normalised residual transform ``F(ω)`` of a plan, vectorised over ``omega``.

    Exact for polynomial, step, shaped and flatness plans.

    Parameters
    ----------
    plan : Trajectory
        Rest-to-rest plan (a gravity-compensated plan is reduced to its base plan).
    omega : float or array_like
        Joint frequencies ω [rad/s].

    Returns
    -------
    ndarray of complex
        ``F(ω)`` [-] per unit move, the shape of ``omega``; ``|F|`` is the normalised
        residual amplitude.

    Raises
    ------
    InvalidTypeError
        ``plan`` is not a Trajectory.
    InvalidParameterError
        Non-finite ``omega``.

    Examples
    --------
    >>> import math
    >>> import flexjoint as fj
    >>> omega = fj.JointParams.paper().omega
    >>> plan = fj.HOTP(0.0, 3.0, start=0.0, end=math.radians(10))
    >>> abs(fj.plan_transform(plan, [omega, 2 * omega])).round(6)
    array([0.003358, 0.00615 ])
    """
    if not isinstance(plan, Trajectory):
        raise InvalidTypeError(f"plan must be a Trajectory, got {type(plan).__name__}")
    omega = check_array("omega", omega)
    plan = compensated_plan(plan)
    if isinstance(plan, PolynomialTrajectory):
        from flexjoint.analysis.vibration import residual_transform

        return residual_transform(plan.coefficients, omega * plan.t_f)
    if isinstance(plan, ShapedTrajectory):
        return plan.shaper.transform(omega) * plan_transform(plan.base, omega)
    return base_transform(plan, omega)


def sensitivity_curve(plan: Trajectory, omega0: float, errors=None) -> tuple[np.ndarray,
                                                                              np.ndarray]:
    """Normalised residual ``|F((1+δ)ω₀)|`` versus relative frequency error ``δ``.

    Parameters
    ----------
    plan : Trajectory
        Rest-to-rest plan.
    omega0 : float
        Nominal joint frequency [rad/s].
    errors : array_like, optional
        Relative errors δ [-] (default 121 points from −0.3 to +0.3), each > −1.

    Returns
    -------
    errors, residual : ndarray
        δ [-] and the normalised residual amplitude [-] (per unit move).

    Raises
    ------
    InvalidParameterError
        ``omega0`` not finite and > 0, or an error δ <= −1.

    Examples
    --------
    >>> import math
    >>> import flexjoint as fj
    >>> plan = fj.HOTP(0.0, 3.0, start=0.0, end=math.radians(10))
    >>> d, a = fj.sensitivity_curve(plan, fj.JointParams.paper().omega, [-0.1, 0.0, 0.1])
    >>> a.round(4)                      # the residual grows on either side of the design ω
    array([0.0515, 0.0034, 0.0325])
    """
    omega0 = check_positive("omega0", omega0, unit="rad/s")
    d = np.linspace(-0.3, 0.3, 121) if errors is None else check_array("errors", errors)
    if np.any(d <= -1.0):
        raise InvalidParameterError("errors must all be > -1 (omega must stay positive)")
    return d, np.abs(plan_transform(plan, omega0 * (1.0 + d)))


# --------------------------------------------------------------------- link response
def _poly_response(plan: PolynomialTrajectory, omega: float, t: np.ndarray):
    """(η, η̇) of eq. 17 driven by a polynomial ``ϑ̃`` from rest at ``start`` (exact)."""
    c = plan.coefficients
    tf = plan.t_f
    amp = plan.amplitude
    P = np.polynomial.polynomial
    # particular solution in τ: η_p = start + amp Σ (−1)^k p^{(2k)}(τ)/(β^{2k})
    beta = omega * tf
    part = np.zeros(c.size)
    d = c.copy()
    k = 0
    while d.size and np.any(d != 0.0):
        part[: d.size] += (-1.0) ** k * d / beta ** (2 * k)
        d = P.polyder(d, 2) if d.size > 2 else np.zeros(0)
        k += 1
    dpart = P.polyder(part)

    def inside(tt):
        tau = tt / tf
        hp = plan.start + amp * P.polyval(tau, part)
        hpd = amp * P.polyval(tau, dpart) / tf
        a = plan.start - (plan.start + amp * part[0])
        b = -(amp * dpart[0] / tf) / omega
        eta = hp + a * np.cos(omega * tt) + b * np.sin(omega * tt)
        etad = hpd - a * omega * np.sin(omega * tt) + b * omega * np.cos(omega * tt)
        return eta, etad

    e_f, ed_f = inside(np.array(tf))
    tc = np.clip(t, 0.0, tf)
    eta, etad = inside(tc)
    s = t - tf
    free = plan.end + (e_f - plan.end) * np.cos(omega * s) + ed_f / omega * np.sin(omega * s)
    freed = -(e_f - plan.end) * omega * np.sin(omega * s) + ed_f * np.cos(omega * s)
    after = t > tf
    before = t < 0.0
    eta = np.where(after, free, np.where(before, plan.start, eta))
    etad = np.where(after, freed, np.where(before, 0.0, etad))
    return eta, etad


def _response(plan: Trajectory, omega: float, t: np.ndarray):
    if isinstance(plan, PolynomialTrajectory):
        return _poly_response(plan, omega, t)
    if isinstance(plan, Step):
        on = t >= 0.0
        eta = np.where(on, plan.end - (plan.end - plan.start) * np.cos(omega * t), plan.start)
        etad = np.where(on, (plan.end - plan.start) * omega * np.sin(omega * t), 0.0)
        return eta, etad
    if isinstance(plan, ShapedTrajectory):
        eta = np.zeros_like(t)
        etad = np.zeros_like(t)
        for a, ti in zip(plan.shaper.amplitudes, plan.shaper.times, strict=True):
            e, ed = _response(plan.base, omega, t - ti)
            eta = eta + a * e
            etad = etad + a * ed
        return eta, etad
    raise InvalidTypeError(
        f"no closed-form link response for {type(plan).__name__}; use a polynomial, step, "
        "shaped or flatness plan"
    )


def link_response(plan: Trajectory, omega: float, t) -> np.ndarray:
    """Exact link angle and rate of eq. 17 for a motor plan, from rest at ``plan.start``.

    Parameters
    ----------
    plan : Trajectory
        Polynomial, step, shaped or flatness plan (flatness: its compensated ``ϑ̃``).
    omega : float
        Joint frequency of the (possibly perturbed) plant [rad/s].
    t : array_like
        Times [s].

    Returns
    -------
    ndarray, shape (2, *t.shape)
        ``η`` [rad] and ``η̇`` [rad/s].
    """
    omega = check_positive("omega", omega, unit="rad/s")
    t = check_array("t", t)
    eta, etad = _response(compensated_plan(plan), omega, t)
    return np.stack([eta, etad])


def ideal_torque(plan: Trajectory, params: JointParams, t) -> np.ndarray:
    """Exact motor torque realising ``plan`` in the nominal plant (eq. 18 command) [N·m].

    For a flatness plan this is its feed-forward torque. A step-based shaped plan has
    impulsive motor acceleration: its ideal torque is unbounded (``inf`` at the steps is
    not represented; use :func:`peak_ideal_torque`).

    Parameters
    ----------
    plan : Trajectory
        Motor plan ϑ̃ [rad] (eq. 19).
    params : JointParams
        Nominal plant (K [N·m/rad], J_m, J_l [kg·m²], Mgl [N·m]).
    t : array_like
        Times [s].

    Returns
    -------
    ndarray
        ``τ_m(t)`` [N·m], the shape of ``t``.

    Raises
    ------
    InvalidTypeError
        ``params`` is not a JointParams.
    InvalidParameterError
        Non-finite ``t``.

    Examples
    --------
    >>> import math
    >>> import flexjoint as fj
    >>> plan = fj.HOTP(0.0, 3.0, start=0.0, end=math.radians(10))
    >>> fj.ideal_torque(plan, fj.JointParams.paper(), [0.0, 1.5]).round(4)
    array([0.   , 0.834])
    """
    if not isinstance(params, JointParams):
        raise InvalidTypeError(f"params must be a JointParams, got {type(params).__name__}")
    t = check_array("t", t)
    comp = compensated_plan(plan)
    w2 = params.K / params.J_l
    eta, etad = link_response(comp, params.omega, t)
    r = comp.evaluate(t, 2)
    etadd = w2 * (r[0] - eta)
    g = params.Mgl / params.K
    thdd = r[2] + g * (etadd * np.cos(eta) - etad**2 * np.sin(eta))
    return params.J_m * thdd + params.K * (r[0] - eta) + params.Mgl * np.sin(eta)


def _has_step(plan: Trajectory) -> bool:
    if isinstance(plan, Step):
        return True
    return isinstance(plan, ShapedTrajectory) and _has_step(plan.base)


def peak_ideal_torque(plan: Trajectory, params: JointParams, *, n: int = 4001,
                      t_end: float | None = None) -> float:
    """``max |τ|`` of :func:`ideal_torque` on ``[0, t_end]`` (default the plan's end) [N·m].

    Sampled on ``n`` points plus both sides of every breakpoint; ``inf`` for step-based plans.

    Parameters
    ----------
    plan : Trajectory
        Motor plan ϑ̃ [rad].
    params : JointParams
        Nominal plant.
    n : int
        Number of sample times on ``[0, t_end]``.
    t_end : float, optional
        End of the window [s] (default the plan's ``t_f``).

    Returns
    -------
    float
        The peak torque [N·m] (``inf`` for a step-based plan).

    Raises
    ------
    InvalidParameterError
        ``t_end`` not finite and > 0.
    InvalidTypeError
        ``params`` is not a JointParams.

    Examples
    --------
    >>> import math
    >>> import flexjoint as fj
    >>> plan = fj.HOTP(0.0, 3.0, start=0.0, end=math.radians(10))
    >>> round(fj.peak_ideal_torque(plan, fj.JointParams.paper()), 3)     # [N·m]
    2.901
    """
    if _has_step(compensated_plan(plan)):
        return float("inf")
    t_end = plan.t_f if t_end is None else check_positive("t_end", t_end, unit="s")
    t = np.linspace(0.0, t_end, n)
    comp = compensated_plan(plan)
    if isinstance(comp, ShapedTrajectory):
        bp = np.asarray(comp.breakpoints)
        eps = 1e-9 * max(1.0, t_end)
        t = np.unique(np.concatenate([t, np.clip(np.concatenate([bp - eps, bp + eps]),
                                                 0.0, t_end)]))
    return float(np.max(np.abs(ideal_torque(plan, params, t))))


# ------------------------------------------------------------ optimisation beyond paper
@dataclass(frozen=True)
class WorstCasePlan:
    """Degree-n family plan minimising the worst residual over a frequency band.

    Attributes
    ----------
    coefficients : ndarray
        Ascending normalised coefficients.
    worst_residual : float
        ``max |F(ω)|`` over the band (normalised, per unit move).
    band : tuple of float
        Frequency band [rad/s].
    t_f : float
        Duration [s].
    pso : PSOResult
        The optimiser's result (history, seed).
    """

    coefficients: np.ndarray
    worst_residual: float
    band: tuple[float, float]
    t_f: float
    degree: int
    pso: object = field(repr=False)

    def trajectory(self, start: float = 0.0, end: float = 1.0) -> PolynomialTrajectory:
        return PolynomialTrajectory(self.coefficients, self.t_f, start, end)

    def to_dict(self) -> dict:
        return {"coefficients": self.coefficients.tolist(),
                "worst_residual_normalised": self.worst_residual,
                "band_rad_s": list(self.band), "t_f_s": self.t_f, "degree": self.degree,
                "seed": getattr(self.pso, "seed", None),
                "history": np.asarray(getattr(self.pso, "history", [])).tolist()}


def worst_case_plan(t_f: float, band, *, degree: int = 9,
                    n_omega: int = 61, n_particles: int = 50, iterations: int = 200,
                    rng=None) -> WorstCasePlan:
    """PSO over the free coefficients of the degree-``degree`` family (see
    :mod:`flexjoint.trajectories.families`) minimising ``max_{ω ∈ band} |F(ω t_f)|``.

    Parameters
    ----------
    t_f : float
        Duration [s].
    band : (float, float)
        Frequency band [rad/s], e.g. ω₀·(0.9, 1.1).
    degree : int
        Family degree (6 = the paper's HOTP with ``c_0 = −ε6``), 6..12.
    n_omega : int
        Frequencies sampled in the band.
    rng : Generator, int or None
        Seed for the PSO (recorded).
    """
    from flexjoint._pso import pso
    from flexjoint.errors import check_int
    from flexjoint.trajectories.families import _transforms, family_basis

    t_f = check_positive("t_f", t_f, unit="s")
    lo, hi = check_bounds("band", band, unit="rad/s")
    check_positive("band[0]", lo, unit="rad/s")
    n_omega = check_int("n_omega", n_omega, minimum=2)
    degree = check_int("degree", degree, minimum=6)
    part, null = family_basis(degree)
    w = np.linspace(lo, hi, n_omega)
    f0 = np.array([_transforms(part, wi * t_f)[0] for wi in w])  # (m,)
    fn = np.array([_transforms(null, wi * t_f)[0] for wi in w])  # (m, k)
    # The monomial null basis is badly conditioned (huge cancelling coefficients), so the
    # swarm searches in the orthonormal coordinates y of the linear map c -> (Re F, Im F):
    # A = U S Vᵀ, c = V S⁻¹ y, (Re F, Im F) = b0 + U y; the box is |y_i| <= 1.5 |b0|.
    A = np.vstack([fn.real, fn.imag])
    b0 = np.concatenate([f0.real, f0.imag])
    U, S, Vt = np.linalg.svd(A, full_matrices=False)
    keep = S > 1e-12 * S[0]
    U, S, Vt = U[:, keep], S[keep], Vt[keep]
    m = w.size

    def objective(y):
        v = b0[None, :] + y @ U.T
        return np.max(np.hypot(v[:, :m], v[:, m:]), axis=1)

    radius = 1.5 * float(np.linalg.norm(b0)) + 1e-300
    res = pso(objective, [(-radius, radius)] * S.size, n_particles=n_particles,
              iterations=iterations, rng=rng)
    c = Vt.T @ (np.asarray(res.best_position) / S)
    return WorstCasePlan(coefficients=part + c @ null, worst_residual=float(res.best_cost),
                         band=(lo, hi), t_f=t_f, degree=degree, pso=res)


@dataclass(frozen=True)
class MinimumDuration:
    """Shortest duration meeting a residual tolerance and a peak-torque limit.

    Attributes
    ----------
    planner : str
    t_f : float
        Shortest feasible duration found [s] (``nan`` if none in the search range).
    peak_torque : float
        Peak ideal torque at that duration [N·m].
    residual : float
        Normalised residual at the nominal frequency.
    parameters : dict
        Planner parameters at the optimum (e.g. ``eps6``).
    """

    planner: str
    t_f: float
    peak_torque: float
    residual: float
    parameters: dict
    seed: int | None = None

    def to_dict(self) -> dict:
        def fin(v):
            return None if not np.isfinite(v) else float(v)

        return {"planner": self.planner, "t_f_s": fin(self.t_f),
                "peak_torque_Nm": fin(self.peak_torque), "residual_normalised": fin(self.residual),
                "parameters": self.parameters, "seed": self.seed}


def minimum_duration(planner: str | Callable[[float], Trajectory], params: JointParams, *,
                     eta0: float, etaf: float, torque_limit: float, tol: float = 1e-3,
                     t_range=(0.3, 8.0), rng=None, iterations: int = 60) -> MinimumDuration:
    """Shortest ``t_f`` with normalised residual ``<= tol`` and peak ideal torque ``<= limit``.

    Parameters
    ----------
    planner : {"hotp"} or callable
        ``"hotp"``: PSO over (ε6, t_f) ∈ [0, 1] × t_range with the paper's swarm, cost
        ``t_f`` plus a large penalty for violated constraints (H1's :func:`pso`). A callable
        ``t_f -> Trajectory`` (e.g. flatness, zero-residual family): a 1-D scan of t_f on a
        grid refined by bisection at the first feasible duration.
    params : JointParams
    eta0, etaf : float
        Move [rad].
    torque_limit : float
        Peak |τ| limit [N·m].
    tol : float
        Residual tolerance (normalised, per unit move).
    """
    if not isinstance(params, JointParams):
        raise InvalidTypeError(f"params must be a JointParams, got {type(params).__name__}")
    eta0 = check_real("eta0", eta0)
    etaf = check_real("etaf", etaf)
    limit = check_positive("torque_limit", torque_limit, unit="N·m")
    tol = check_in_range("tol", tol, 0.0, None, lo_open=False)
    lo, hi = check_bounds("t_range", t_range, unit="s")
    check_positive("t_range[0]", lo, unit="s")
    w = params.omega

    if planner == "hotp":
        from flexjoint._pso import pso
        from flexjoint.trajectories.polynomial import HOTP

        def cost_one(e6, tf):
            tr = HOTP(e6, tf, eta0, etaf)
            r = float(np.abs(plan_transform(tr, w)))
            tq = peak_ideal_torque(tr, params, n=401)
            viol = max(0.0, r / max(tol, 1e-300) - 1.0) + max(0.0, tq / limit - 1.0)
            if viol > 0.0:
                return hi + 1.0 + tf + viol, r, tq
            return tf, r, tq

        def objective(x):
            return np.array([cost_one(e6, tf)[0] for e6, tf in x])

        res = pso(objective, [(0.0, 1.0), (lo, hi)], n_particles=50, iterations=iterations,
                  rng=rng)
        e6, tf = (float(v) for v in res.best_position)
        c, r, _ = cost_one(e6, tf)
        if c > hi:
            return MinimumDuration("hotp", float("nan"), float("nan"), r, {"eps6": e6},
                                   res.seed)
        tq = peak_ideal_torque(HOTP(e6, tf, eta0, etaf), params)
        return MinimumDuration("hotp", tf, tq, r, {"eps6": e6}, res.seed)
    if not callable(planner):
        raise InvalidParameterError(
            f"planner must be 'hotp' or a callable t_f -> Trajectory, got {planner!r}"
        )

    def feasible(tf, full=False):
        tr = planner(tf)
        r = float(np.abs(plan_transform(tr, w)))
        if r > tol and not full:     # infeasible already: the torque is not needed
            return False, r, float("nan")
        tq = peak_ideal_torque(tr, params, n=801)
        return (r <= tol and tq <= limit), r, tq

    grid = np.linspace(lo, hi, 300)
    prev = None
    for tf in grid:
        ok, _, _ = feasible(tf)
        if ok:
            break
        prev = tf
    else:
        return MinimumDuration(getattr(planner, "__name__", "custom"), float("nan"),
                               float("nan"), float("nan"), {})
    a, b = (prev, tf) if prev is not None else (tf, tf)
    for _ in range(40 if prev is not None else 0):
        m = 0.5 * (a + b)
        if feasible(m)[0]:
            b = m
        else:
            a = m
    ok, r, tq = feasible(b, full=True)
    return MinimumDuration(getattr(planner, "__name__", "custom"), float(b), tq, r, {})
