"""Richer rest-to-rest polynomial families: zero-residual and robust motor plans.

All normalised motor plans ``p`` of degree ``n`` with the HOTP's boundary conditions
(``p(0) = 0``, ``p(1) = 1``, ``p' = p'' = 0`` at both ends: 6 linear conditions) form an
affine space of dimension ``k = n − 5``:

    p(τ) = q(τ) + Σ_{j<k} c_j N_j(τ),   q = 10τ³ − 15τ⁴ + 6τ⁵ (quintic),
    N_j(τ) = τ^{3+j} (1 − τ)³           (vanish with p', p'' at both ends).

The HOTP of eq. 47 is ``n = 6`` with ``c_0 = −ε6``. The residual transform
``F(β) = ∫₀¹ p'(τ) e^{−iβτ} dτ`` (``β = ω t_f``, :mod:`flexjoint.analysis.vibration`) is *affine*
in ``c``: ``F = F_q(β) + Σ c_j F_j(β)``. At fixed ``t_f``:

* zero residual ``F = 0`` is 2 real linear equations (Re, Im) -> needs ``k ≥ 2`` (n ≥ 7);
* robust (zero residual and zero ``dF/dω = t_f dF/dβ``, like ZVD) is 4 real equations
  -> ``k ≥ 4`` (n ≥ 9), with ``dF/dβ = −i ∫₀¹ τ p'(τ) e^{−iβτ} dτ``.

Surplus freedom is spent minimising ``∫₀¹ p''(τ)² dτ`` (acceleration energy, a proxy for
peak torque) or ``‖c‖²`` (equality-constrained least squares, solved through its KKT system).

What the paper's single ε6 can and cannot do
--------------------------------------------
For ``n = 6``, ``F = F_q + ε6 F_6`` with one *real* parameter: a point moving on a
straight line in the complex plane. It passes through 0 only if ``F_q`` and ``F_6`` are
collinear, one real condition on ``β``, so at most at isolated durations. Worse, both
basis functions are symmetric about τ = 1/2 (``q(1−τ) = 1 − q(τ)``,
``N_0(1−τ) = N_0(τ)``): ``q'`` is even and ``N_0'`` odd about 1/2, hence
``F_q = e^{−iβ/2} R_q(β)`` and ``F_6 = −i e^{−iβ/2} R_6(β)`` with *real* ``R_q, R_6``.
They are always perpendicular, so ``|F|² = R_q² + ε6² R_6²``: at any fixed ``t_f`` the
best ε6 is 0 (the quintic) and the residual vanishes only at the quintic's own zeros
``R_q(ω t_f) = 0`` (t_f ≈ 2.976 s and 4.697 s for the paper's ω = √15 rad/s). See
:func:`hotp_decomposition` and :func:`quintic_zero_durations`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexjoint.errors import InvalidParameterError, check_int, check_positive
from flexjoint.trajectories.polynomial import PolynomialTrajectory

__all__ = [
    "MAX_FAMILY_DEGREE",
    "family_basis",
    "FamilyPlan",
    "zero_residual_plan",
    "hotp_decomposition",
    "quintic_zero_durations",
]

MAX_FAMILY_DEGREE = 12
_QUINTIC = np.array([0.0, 0.0, 0.0, 10.0, -15.0, 6.0])
_OBJECTIVES = ("min_acceleration", "min_norm")


def family_basis(degree: int) -> tuple[np.ndarray, np.ndarray]:
    """Particular plan and null-space basis of the degree-``degree`` family.

    Returns
    -------
    particular : ndarray, shape (degree+1,)
        Ascending coefficients of the quintic, zero-padded.
    null : ndarray, shape (k, degree+1)
        Ascending coefficients of ``N_j = τ^{3+j}(1−τ)³``, ``j = 0..k−1``, ``k = degree − 5``.
    """
    degree = check_int("degree", degree, minimum=5)
    if degree > MAX_FAMILY_DEGREE:
        raise InvalidParameterError(
            f"degree must be <= {MAX_FAMILY_DEGREE}, got {degree}; monomial coefficients "
            "become ill-conditioned beyond that"
        )
    n1 = degree + 1
    part = np.zeros(n1)
    part[:6] = _QUINTIC
    k = degree - 5
    null = np.zeros((k, n1))
    base = np.polynomial.polynomial.polypow([1.0, -1.0], 3)  # (1-τ)^3
    for j in range(k):
        null[j, 3 + j : 3 + j + 4] = base
    return part, null


def _deriv(c: np.ndarray) -> np.ndarray:
    return c[..., 1:] * np.arange(1, c.shape[-1])


def _transforms(coeffs: np.ndarray, beta: float) -> tuple[np.ndarray, np.ndarray]:
    """F(β) and dF/dβ for each row of ascending coefficients."""
    from flexjoint._polyexp import poly_exp_integral

    d = _deriv(coeffs)
    f = poly_exp_integral(d, beta)
    td = np.concatenate([np.zeros(d.shape[:-1] + (1,)), d], axis=-1)  # τ p'(τ)
    df = -1j * poly_exp_integral(td, beta)
    return f, df


def _accel_gram(part: np.ndarray, null: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Q_ij = ∫ N_i'' N_j'' dτ and q_i = ∫ q'' N_i'' dτ on [0, 1] (depends on the degree
    only: computed once per basis, the same numbers every call)."""
    key = (part.tobytes(), null.tobytes(), null.shape)
    hit = _GRAM_CACHE.get(key)
    if hit is None:
        hit = _GRAM_CACHE[key] = _accel_gram_uncached(part, null)
    return hit[0].copy(), hit[1].copy()


_GRAM_CACHE: dict = {}


def _accel_gram_uncached(part: np.ndarray, null: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    P = np.polynomial.Polynomial
    n2 = [P(r).deriv(2) for r in null]
    q2 = P(part).deriv(2)
    k = len(n2)
    Q = np.empty((k, k))
    qv = np.empty(k)
    for i in range(k):
        qv[i] = (q2 * n2[i]).integ()(1.0)
        for j in range(k):
            Q[i, j] = (n2[i] * n2[j]).integ()(1.0)
    return Q, qv


@dataclass(frozen=True)
class FamilyPlan:
    """A zero-residual (optionally robust) member of a polynomial family.

    Attributes
    ----------
    coefficients : ndarray
        Ascending normalised coefficients of ``p``.
    free : ndarray
        Free coefficients ``c_j`` of the null-space basis.
    degree, t_f, omega, robust, objective :
        Design inputs (t_f in s, omega in rad/s).
    residual : float
        ``|F(ω t_f)|`` at the design frequency (normalised amplitude, ~1e-16).
    residual_slope : float
        ``|dF/dω|`` at the design frequency [s] (0 for robust plans).
    acceleration_energy : float
        ``∫₀¹ p''(τ)² dτ``.

    Examples
    --------
    >>> import flexjoint as fj
    >>> fam = fj.zero_residual_plan(3.0, fj.JointParams.paper().omega)   # t_f = 3 s
    >>> fam.degree, bool(fam.residual < 1e-12)
    (7, True)
    """

    coefficients: np.ndarray
    free: np.ndarray
    degree: int
    t_f: float
    omega: float
    robust: bool
    objective: str
    residual: float
    residual_slope: float
    acceleration_energy: float

    def trajectory(self, start: float = 0.0, end: float = 1.0) -> PolynomialTrajectory:
        """The plan as a motor reference from ``start`` to ``end`` [rad] (a
        :class:`~flexjoint.PolynomialTrajectory`).

        Parameters
        ----------
        start, end : float
            Initial and final angle [rad].

        Returns
        -------
        PolynomialTrajectory
            Of duration ``t_f`` [s].

        Examples
        --------
        >>> import flexjoint as fj
        >>> fam = fj.zero_residual_plan(3.0, fj.JointParams.paper().omega)
        >>> ref = fam.trajectory(0.0, 1.0)
        >>> ref, round(float(ref(3.0)), 9)                  # at t_f: the end angle [rad]
        (PolynomialTrajectory(t_f=3.0, start=0.0, end=1.0), 1.0)
        """
        return PolynomialTrajectory(self.coefficients, self.t_f, start, end)

    def to_dict(self) -> dict:
        """Plain-data form (JSON friendly; keys carry their units).

        Returns
        -------
        dict
            ``coefficients``, ``free``, ``degree``, ``t_f_s``, ``omega_rad_s``, ``robust``,
            ``objective``, ``residual_normalised``, ``residual_slope_s`` and
            ``acceleration_energy``.

        Examples
        --------
        >>> import flexjoint as fj
        >>> d = fj.zero_residual_plan(3.0, fj.JointParams.paper().omega).to_dict()
        >>> d["degree"], d["t_f_s"]                                        # t_f [s]
        (7, 3.0)
        """
        return {"coefficients": self.coefficients.tolist(), "free": self.free.tolist(),
                "degree": self.degree, "t_f_s": self.t_f, "omega_rad_s": self.omega,
                "robust": self.robust, "objective": self.objective,
                "residual_normalised": self.residual, "residual_slope_s": self.residual_slope,
                "acceleration_energy": self.acceleration_energy}


def zero_residual_plan(t_f: float, omega: float, *, degree: int | None = None,
                       robust: bool = False, objective: str = "min_acceleration") -> FamilyPlan:
    """Coefficients that cancel the residual vibration exactly at ``omega`` for this ``t_f``.

    Parameters
    ----------
    t_f : float
        Duration [s], > 0.
    omega : float
        Design joint frequency ω = √(K/J_l) [rad/s], > 0.
    degree : int, optional
        Polynomial degree, ``7 <= degree <= 12`` (``9 <= degree`` if ``robust``).
        Default: 7 (zero residual) or 9 (robust), the smallest that works.
    robust : bool
        Also cancel ``dF/dω`` at ``omega`` (first-order insensitivity to frequency error).
    objective : {"min_acceleration", "min_norm"}
        How surplus freedom (k > number of conditions) is used.

    Returns
    -------
    FamilyPlan
        The coefficients, the residual at ``omega`` (≈ 0, per unit move) and its slope;
        ``.trajectory(start, end)`` is the plan as a motor reference [rad].

    Raises
    ------
    InvalidParameterError
        Bad inputs, too few free coefficients, or a duration at which the conditions are
        singular (then choose a slightly different ``t_f`` or a higher degree).

    Examples
    --------
    >>> import flexjoint as fj
    >>> w = fj.JointParams.paper().omega                  # rad/s
    >>> fam = fj.zero_residual_plan(3.0, w)               # degree 7, 3 s
    >>> fam.degree, fam.residual < 1e-12
    (7, True)
    >>> plan = fam.trajectory(0.0, 1.0)                   # rad
    >>> round(float(plan(1.5)), 6)
    0.5
    """
    t_f = check_positive("t_f", t_f, unit="s")
    omega = check_positive("omega", omega, unit="rad/s")
    if objective not in _OBJECTIVES:
        raise InvalidParameterError(
            f"objective must be one of {', '.join(_OBJECTIVES)}, got {objective!r}"
        )
    need = 4 if robust else 2
    if degree is None:
        degree = 5 + need  # 7 or 9
    degree = check_int("degree", degree, minimum=1)
    if degree - 5 < need:
        raise InvalidParameterError(
            f"degree must be >= {5 + need} for a {'robust' if robust else 'zero-residual'} "
            f"plan ({need} real conditions need {need} free coefficients), got {degree}; "
            f"pass degree={5 + need} or more"
        )
    part, null = family_basis(degree)
    beta = omega * t_f
    f_p, df_p = _transforms(part, beta)
    f_n, df_n = _transforms(null, beta)
    rows = [f_n.real, f_n.imag]
    rhs = [-f_p.real, -f_p.imag]
    if robust:
        rows += [df_n.real, df_n.imag]
        rhs += [-df_p.real, -df_p.imag]
    E = np.vstack(rows)
    f = np.array(rhs, dtype=float)
    k = null.shape[0]
    if objective == "min_acceleration":
        Q, qv = _accel_gram(part, null)
    else:
        Q, qv = np.eye(k), np.zeros(k)
    m = E.shape[0]
    kkt = np.block([[2.0 * Q, E.T], [E, np.zeros((m, m))]])
    sv = np.linalg.svd(E, compute_uv=False)
    if sv[-1] < 1e-10 * max(1.0, sv[0]):
        raise InvalidParameterError(
            f"the residual conditions are singular at t_f={t_f!r} s (omega*t_f={beta:.6g}); "
            "choose a slightly different t_f or a higher degree"
        )
    sol = np.linalg.solve(kkt, np.concatenate([-2.0 * qv, f]))
    c = sol[:k]
    coeffs = part + c @ null
    F, dF = _transforms(coeffs, beta)
    acc = np.polynomial.Polynomial(coeffs).deriv(2)
    return FamilyPlan(coefficients=coeffs, free=c, degree=degree, t_f=t_f, omega=omega,
                      robust=bool(robust), objective=objective, residual=float(abs(F)),
                      residual_slope=float(abs(dF) * t_f),
                      acceleration_energy=float((acc * acc).integ()(1.0)))


def hotp_decomposition(beta) -> tuple[np.ndarray, np.ndarray]:
    """Real amplitudes ``R_q, R_6`` with ``F_HOTP(β) = e^{−iβ/2} (R_q(β) − i ε6 R_6(β))``.

    ``R_q = Re(e^{iβ/2} F_q)`` (quintic) and ``R_6`` from the ε6 direction of eq. 47
    (``−N_0``). The imaginary remainders are zero by symmetry (to rounding), which is what
    makes ε6 powerless at a fixed t_f: ``|F|² = R_q² + ε6² R_6²``.
    """
    beta = np.asarray(beta, dtype=float)
    rot = np.exp(0.5j * beta)
    fq = _transforms(np.array([0, 0, 0, 10.0, -15.0, 6.0]), beta)[0] * rot
    f6 = _transforms(np.array([0, 0, 0, -1.0, 3.0, -3.0, 1.0]), beta)[0] * rot
    return fq.real, (1j * f6).real


def quintic_zero_durations(omega: float, t_max: float, *, t_min: float = 0.0) -> np.ndarray:
    """Durations ``t_f`` in ``(t_min, t_max]`` [s] at which the quintic (HOTP, ε6 = 0) has
    exactly zero residual at ``omega`` [rad/s]: the only zero-residual HOTPs (roots of R_q)."""
    from scipy.optimize import brentq

    omega = check_positive("omega", omega, unit="rad/s")
    t_max = check_positive("t_max", t_max, unit="s")
    tf = np.linspace(max(t_min, 1e-6), t_max, 20001)
    r = hotp_decomposition(omega * tf)[0]
    out = []
    for i in np.nonzero(np.sign(r[1:]) * np.sign(r[:-1]) < 0)[0]:
        out.append(brentq(lambda x: hotp_decomposition(omega * x)[0], tf[i], tf[i + 1],
                          xtol=1e-14))
    return np.array(out)
