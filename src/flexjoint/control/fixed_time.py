"""Fixed-time nonsingular terminal sliding-mode controller (section 3.3, eqs. 49-54).

Readings (evidence in ``docs/paper-errata.md``, section "Tracking control"):

* ``sig(x)^p = |x|^p sign(x)`` (signed power), not the sigmoid printed after eq. 8.
* Eq. 49's factor ``-π/(2(T_e - T_s)α)`` is *positive* because ``T_s > T_e > 0``; we write it
  ``c = π/(2(T_s - T_e)α) > 0`` so ``s = e2 + c (f(e1) + sig(e1)^{1+α})``.
* Eq. 50 as printed is discontinuous at ``|e1| = ξ`` unless ``ξ = α``; the default
  ``fe1="c1"`` uses the coefficients that match value and slope of ``sig(e1)^{1-α}`` at
  ``|e1| = ξ`` (they reduce to the printed ones when ``ξ = α``); ``fe1="literal"`` keeps
  the printed coefficients.
* Eq. 54 with ``c``: ``u = -φ - c (f'(e1) + (1+α)|e1|^α) e2 - k_s (sig(s)^{1+α_s} +
  sig(s)^{1-α_s})``, ``k_s = π/(2 T_s α_s)``, giving ``ṡ = -k_s(...)`` when ``d = 0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from flexjoint._math import sig
from flexjoint.control.base import DEFAULT_SAMPLE_TIME, Controller, check_sample_time
from flexjoint.errors import (
    InvalidParameterError,
    check_in_range,
    check_positive,
    suggest_keywords,
    warn_doubtful,
)

__all__ = ["FixedTimeNTSMC", "fe1_coefficients", "ARM_XI"]

#: the switching radius ξ [rad] of the fixed-time NTSMC on the multi-link arms, one value for
#: ``arm track``, ``arm compare``, the arm sweep and the report: 0.35 lies inside the paper's
#: own (0, 1/e) (the proof's sign argument, A.13, holds), unlike its single-joint 0.55
ARM_XI = 0.35

_FE1_FORMS = ("c1", "literal")


def fe1_coefficients(alpha: float, xi: float, form: str = "c1") -> tuple[float, float]:
    """Coefficients ``(a, b)`` of ``f(e1) = a sig(e1)^{2-α} + b e1 ξ^{|e1|}`` on ``|e1| <= ξ``.

    ``form="literal"`` (eq. 50 as printed): ``a = (-1 - ln ξ)/D``, ``b = ξ^{-2α}/D`` with
    ``D = 1 - α - ξ ln ξ``. ``form="c1"``: the unique ``(a, b)`` making ``f`` and ``f'``
    continuous at ``|e1| = ξ``: ``a = (-α - ξ ln ξ)/(ξ D)``, ``b = ξ^{-α-ξ}/D``
    (equal to the literal ones iff ``ξ = α``).
    """
    lx = math.log(xi)
    D = 1.0 - alpha - xi * lx
    if form == "literal":
        return (-1.0 - lx) / D, xi ** (-2.0 * alpha) / D
    if form == "c1":
        return (-alpha - xi * lx) / (xi * D), xi ** (-alpha - xi) / D
    raise InvalidParameterError(
        f"fe1 must be one of {', '.join(map(repr, _FE1_FORMS))}, got {form!r}; "
        "use 'c1' (continuously differentiable, default) or 'literal' (eq. 50 as printed)"
    )


@suggest_keywords
@dataclass(frozen=True)
class FixedTimeNTSMC(Controller):
    """Fixed-time NTSMC of eqs. 49-54 (the paper's proposed controller).

    Parameters
    ----------
    alpha : float
        Surface exponent α, 0 < α < 1 (paper: 0.6).
    xi : float
        Switching radius ξ > 0 of the nonsingular function f (eq. 50) [rad] (paper: 0.55).
        The paper asks for ξ in (0, 1/e) and then uses 0.55: values >= 1/e are accepted
        with a :class:`~flexjoint.errors.DoubtfulSettingWarning`.
    T_e : float
        Fixed-time parameter T_e [s], 0 < T_e < T_s (paper: 0.3).
    T_s : float
        Fixed-time parameter T_s [s] (paper: 1 or 2).
    alpha_s : float
        Reaching-law exponent α_s, 0 < α_s < 1 (paper: 0.1).
    fe1 : {"c1", "literal"}
        Form of f on ``|e1| <= ξ`` (see :func:`fe1_coefficients`).
    sample_time : float, default 5e-4
        Sample time of the digital controller [s]: the law is evaluated every
        ``sample_time`` and its torque held (zero-order hold; default 2 kHz); ``0`` is the
        continuous-time idealisation.

    Raises
    ------
    InvalidParameterError
        A gain outside its range (``0 < alpha, alpha_s < 1``, ``xi, T_e, T_s > 0``,
        ``T_s > T_e``), an unknown ``fe1`` or a negative ``sample_time``; an unknown
        keyword is refused with the closest valid one.

    Warns
    -----
    DoubtfulSettingWarning
        ``xi >= 1/e`` (outside the paper's proof, as its own 0.55).

    See Also
    --------
    FiniteTimeNTSMC : the comparison controller of section 4.2.
    flexjoint.simulate : runs a controller on the plant.

    Notes
    -----
    Methods: :meth:`evaluate` (``u``, ``ż`` and ``s`` for the error system, validated),
    :meth:`sliding_surface` (eq. 49), :meth:`fe1_value` / :meth:`fe1_derivative`
    (eqs. 50-51), :meth:`time_bounds` (Lemma 6's bounds on the reaching and convergence
    times), :meth:`with_sample_time`; properties :attr:`c` and :attr:`k_s` (the gains of
    eqs. 49 and 54, [1/s]).

    Examples
    --------
    The paper's gains (section 4.2) with T_s = 1 s, and the proven time bounds:

    >>> import flexjoint as fj
    >>> ctrl = fj.FixedTimeNTSMC(alpha=0.6, xi=0.35, T_e=0.3, T_s=1.0, alpha_s=0.1)
    >>> ctrl.sample_time, ctrl.sampled
    (0.0005, True)
    >>> round(ctrl.k_s, 4)                      # π / (2 T_s α_s) [1/s]
    15.708
    >>> out = ctrl.evaluate(0.0, e1=0.01, e2=0.0, phi=0.0)   # rad, rad/s, rad/s²
    >>> bool(out.u < 0.0), round(float(out.s), 4)            # u [rad/s²], s [rad/s]
    (True, 0.128)
    """

    alpha: float = 0.6
    xi: float = 0.55
    T_e: float = 0.3
    T_s: float = 1.0
    alpha_s: float = 0.1
    fe1: str = "c1"
    sample_time: float = DEFAULT_SAMPLE_TIME

    n_states: ClassVar[int] = 0
    name: ClassVar[str] = "fixed-time"
    #: Lipschitz away from s = 0: adaptive integrators are accurate and fast (solver="auto")
    prefers_adaptive: ClassVar[bool] = True

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "sample_time", check_sample_time(self.sample_time))
        set_(self, "alpha", check_in_range("alpha", self.alpha, 0.0, 1.0))
        set_(self, "alpha_s", check_in_range("alpha_s", self.alpha_s, 0.0, 1.0))
        set_(self, "xi", check_positive("xi", self.xi, unit="rad"))
        set_(self, "T_e", check_positive("T_e", self.T_e, unit="s"))
        set_(self, "T_s", check_positive("T_s", self.T_s, unit="s"))
        if not self.T_s > self.T_e:
            raise InvalidParameterError(
                f"T_s must be > T_e (Assumption 3: T_s > T_e > 0), got T_s={self.T_s!r} s, "
                f"T_e={self.T_e!r} s; increase T_s or decrease T_e"
            )
        if not isinstance(self.fe1, str) or self.fe1 not in _FE1_FORMS:
            raise InvalidParameterError(
                f"fe1 must be one of {', '.join(map(repr, _FE1_FORMS))}, got {self.fe1!r}; "
                "use 'c1' (continuously differentiable, default) or 'literal' (eq. 50 as printed)"
            )
        if self.xi >= 1.0 / math.e:
            warn_doubtful(
                f"xi={self.xi!r} is outside (0, 1/e) = (0, 0.3679) required by the paper's proof "
                "(A.13); the paper itself uses xi=0.55. The controller still works (f is "
                "increasing for the paper's values) but the proof's sign argument does not apply",
                stacklevel=4,
            )
        D = 1.0 - self.alpha - self.xi * math.log(self.xi)
        if not D > 0.0:
            raise InvalidParameterError(
                f"alpha={self.alpha!r} and xi={self.xi!r} give 1 - alpha - xi*ln(xi) = {D!r} <= 0, "
                "which eq. 50 divides by; choose a smaller xi (the paper asks for xi in (0, 1/e))"
            )
        try:
            a, b = fe1_coefficients(self.alpha, self.xi, self.fe1)
        except (ZeroDivisionError, OverflowError):
            a = b = math.inf
        if not (math.isfinite(a) and math.isfinite(b)):
            raise InvalidParameterError(
                f"xi={self.xi!r} rad is too small: the coefficients of f(e1) (eq. 50, ∝ 1/ξ and "
                f"ξ^(−α−ξ)) overflow; choose xi >= 1e-6 rad (the paper uses 0.55)")
        set_(self, "_a", a)
        set_(self, "_b", b)
        # on s = 0, e1' = -c g(e1) with g = f + sig^{1+α}: e1 -> 0 needs g(e) > 0 for e > 0
        # (f odd). Outside ξ, g = e^{1-α} + e^{1+α} > 0; check the polynomial-exponential part.
        e = np.linspace(self.xi / 2000.0, self.xi, 2000)
        g = a * e ** (2.0 - self.alpha) + b * e * self.xi**e + e ** (1.0 + self.alpha)
        if not np.all(g > 0.0):
            k = int(np.argmin(g))
            raise InvalidParameterError(
                f"alpha={self.alpha!r}, xi={self.xi!r}, fe1={self.fe1!r}: f(e1) + "
                f"sig(e1)^(1+alpha) = {float(g[k]):.4g} <= 0 at e1 = {float(e[k]):.4g} rad, so "
                "the sliding surface has a spurious equilibrium and e1 would not converge; "
                "choose a smaller xi"
            )

    # -- derived constants -----------------------------------------------------------------
    @property
    def c(self) -> float:
        """Surface gain ``c = π/(2(T_s - T_e)α) = -π/(2(T_e - T_s)α)`` of eq. 49 [1/s]."""
        return math.pi / (2.0 * (self.T_s - self.T_e) * self.alpha)

    @property
    def k_s(self) -> float:
        """Reaching-law gain ``k_s = π/(2 T_s α_s)`` of eq. 54 [1/s]."""
        return math.pi / (2.0 * self.T_s * self.alpha_s)

    @property
    def fe1_coefficients(self) -> tuple[float, float]:
        """``(a, b)`` used on ``|e1| <= ξ``."""
        return self._a, self._b  # type: ignore[attr-defined]

    def gains(self):
        """The design parameters of eqs. 49-54 as a plain dict.

        Returns
        -------
        dict
            ``alpha``, ``xi`` [rad], ``T_e`` [s], ``T_s`` [s], ``alpha_s`` and ``fe1``.

        Examples
        --------
        >>> import flexjoint as fj
        >>> fj.FixedTimeNTSMC(xi=0.3).gains()
        {'alpha': 0.6, 'xi': 0.3, 'T_e': 0.3, 'T_s': 1.0, 'alpha_s': 0.1, 'fe1': 'c1'}
        """
        return {"alpha": self.alpha, "xi": self.xi, "T_e": self.T_e, "T_s": self.T_s,
                "alpha_s": self.alpha_s, "fe1": self.fe1}

    # -- the nonsingular function and the surface ----------------------------------------------
    def fe1_value(self, e1):
        """``f(e1)`` of eq. 50 [rad^{1-α}]: odd, ``a sig^{2-α} + b e1 ξ^|e1|`` inside ``ξ``.

        Parameters
        ----------
        e1 : float or array_like
            Position error [rad].

        Returns
        -------
        ndarray
            ``f(e1)`` [rad^{1-α}], the shape of ``e1`` (``sig(e1)^{1-α}`` outside ``ξ``).

        Examples
        --------
        >>> import flexjoint as fj
        >>> fj.FixedTimeNTSMC(xi=0.35).fe1_value([0.1, 0.5]).round(4)
        array([0.2836, 0.7579])
        """
        e1 = np.asarray(e1, dtype=float)
        a, b, xi, al = self._a, self._b, self.xi, self.alpha  # type: ignore[attr-defined]
        ae = np.abs(e1)
        inside = a * sig(e1, 2.0 - al) + b * e1 * xi**ae
        outside = sig(e1, 1.0 - al)
        return np.where(ae <= xi, inside, outside)

    def fe1_derivative(self, e1):
        """``df/de1`` (eq. 51 divided by e2): finite everywhere, ``b`` at ``e1 = 0``.

        Parameters
        ----------
        e1 : float or array_like
            Tracking error [rad].

        Returns
        -------
        numpy.ndarray
            ``df/de1`` [rad^{-α}], the shape of ``e1``.

        Examples
        --------
        >>> import flexjoint as fj
        >>> fj.FixedTimeNTSMC(xi=0.3).fe1_derivative([0.0, 1.0]).round(4).tolist()
        [3.8824, 0.4]
        """
        e1 = np.asarray(e1, dtype=float)
        a, b, xi, al = self._a, self._b, self.xi, self.alpha  # type: ignore[attr-defined]
        ae = np.abs(e1)
        inside = a * (2.0 - al) * ae ** (1.0 - al) + b * xi**ae * (1.0 + ae * np.log(xi))
        outside = (1.0 - al) * np.maximum(ae, xi) ** (-al)
        return np.where(ae <= xi, inside, outside)

    def sliding_surface(self, e1, e2):
        """``s = e2 + c (f(e1) + sig(e1)^{1+α})`` (eq. 49 with the sign resolved) [rad/s].

        Parameters
        ----------
        e1 : float or array_like
            Position error [rad].
        e2 : float or array_like
            Rate error [rad/s].

        Returns
        -------
        ndarray
            The sliding variable s [rad/s], ``broadcast(e1, e2)``.

        Examples
        --------
        >>> import flexjoint as fj
        >>> round(float(fj.FixedTimeNTSMC(xi=0.35).sliding_surface(0.1, 0.0)), 4)
        1.1545
        """
        e1 = np.asarray(e1, dtype=float)
        f = self.fe1_value(e1) + sig(e1, 1.0 + self.alpha)
        return np.asarray(e2, dtype=float) + self.c * f

    # The field ``fe1`` names the form ("c1"/"literal"), so the function itself is
    # ``fe1_value`` (alias ``f``); a method called ``fe1`` would shadow the dataclass field.
    def f(self, e1):
        """Alias of :meth:`fe1_value`.

        Parameters
        ----------
        e1 : float or array_like
            Tracking error [rad].

        Returns
        -------
        numpy.ndarray
            ``f(e1)`` [rad^{1-α}].

        Examples
        --------
        >>> import flexjoint as fj
        >>> ctrl = fj.FixedTimeNTSMC(xi=0.3)
        >>> bool((ctrl.f([0.1, 1.0]) == ctrl.fe1_value([0.1, 1.0])).all())
        True
        """
        return self.fe1_value(e1)

    # -- the derived time bounds ----------------------------------------------------------------
    def time_bounds(self, tol: float = 1e-3) -> dict[str, float]:
        """Upper bounds [s] implied by Lemma 6 for the nominal loop (d = 0), any initial state.

        * ``reaching_s``: s = 0 after at most ``(2T_s/π) arctan(|s(0)|^{α_s}) < T_s`` (eq. 54
          makes ṡ the Lemma-6 system with T = T_s, μ = α_s); the supremum ``T_s``.
        * ``sliding_outside_s``: on s = 0 with ``|e1| > ξ``, ė1 = -c(sig^{1-α} + sig^{1+α}) is
          Lemma 6 with T = T_s - T_e, μ = α, so ``|e1|`` reaches ξ within
          ``(2(T_s - T_e)/π)(π/2 - arctan(ξ^α))`` (< T_s - T_e) whatever ``|e1|`` was.
        * ``inside_s``: on s = 0 from ``|e1| = ξ`` to ``tol``: exactly
          ``∫_tol^ξ de / (c (f(e) + e^{1+α}))`` (only exponential near 0: e1 → 0
          asymptotically, as Theorem 7 says).
        * ``region_bound_s = reaching + sliding_outside``: bound for ``|e1| <= ξ`` (Theorem 7
          claims ``T_s``); ``convergence_bound_s = region_bound_s + inside_s``: bound for
          ``|e1| < tol``. Both are independent of the initial error (fixed time), neither is T_s.

        Parameters
        ----------
        tol : float
            Tolerance of ``|e1|`` [rad], > 0.

        Returns
        -------
        dict of str -> float
            The bounds above [s], ``paper_claim_s`` (T_s), ``crude_region_bound_s`` and
            ``tol_rad``.

        Raises
        ------
        InvalidParameterError
            ``tol`` not finite and > 0.

        Examples
        --------
        >>> import flexjoint as fj
        >>> b = fj.FixedTimeNTSMC(xi=0.35).time_bounds(1e-3)
        >>> b["reaching_s"], round(b["convergence_bound_s"], 3)     # [s], T_s = 1 s
        (1.0, 1.967)
        """
        from scipy.integrate import quad

        tol = check_positive("tol", tol, unit="rad")
        al, xi, c = self.alpha, self.xi, self.c
        outside = 2.0 * (self.T_s - self.T_e) / math.pi * (math.pi / 2 - math.atan(xi**al))
        if tol >= xi:
            inside = 0.0
        else:
            val, _err = quad(lambda e: 1.0 / (c * (float(self.fe1_value(e)) + e ** (1.0 + al))),
                             tol, xi, limit=200)
            inside = float(val)
        return {
            "reaching_s": float(self.T_s),
            "sliding_outside_s": outside,
            "inside_s": inside,
            "region_bound_s": float(self.T_s) + outside,
            "convergence_bound_s": float(self.T_s) + outside + inside,
            "paper_claim_s": float(self.T_s),
            "crude_region_bound_s": 2.0 * float(self.T_s) - float(self.T_e),
            "tol_rad": tol,
        }

    # -- control law -------------------------------------------------------------------------
    def _law(self, t, e1, e2, phi, z):
        """Eq. 54 (with ``c`` of eq. 49): ``u = −φ − c(f'(e1) + (1+α)|e1|^α) e2 − k_s(...)``."""
        al = self.alpha
        ae = np.abs(e1)
        sg = np.sign(e1)
        c = self.c
        a, b, xi = self._a, self._b, self.xi  # type: ignore[attr-defined]
        inside = ae <= xi
        xi_ae = xi**ae
        ae_al = ae**al
        f_in = (a * ae ** (2.0 - al) + b * ae * xi_ae) * sg
        f_out = ae ** (1.0 - al) * sg
        f = np.where(inside, f_in, f_out)
        fp_in = a * (2.0 - al) * ae ** (1.0 - al) + b * xi_ae * (1.0 + ae * np.log(xi))
        fp_out = (1.0 - al) * np.maximum(ae, xi) ** (-al)
        fp = np.where(inside, fp_in, fp_out)
        s = e2 + c * (f + ae * ae_al * sg)
        as_ = np.abs(s)
        reach = np.sign(s) * (as_ ** (1.0 + self.alpha_s) + as_ ** (1.0 - self.alpha_s))
        u = -phi - c * (fp + (1.0 + al) * ae_al) * e2 - self.k_s * reach
        return u, np.zeros((*np.shape(s), 0)), {"s": s}
