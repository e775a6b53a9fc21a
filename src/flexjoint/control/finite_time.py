"""Finite-time NTSMC of ref. [44] used as the comparison in section 4.2 (eqs. 59-60).

Integral sliding surface with internal state ``z`` (``z(0) = 0``):

* ``ż = q1 sig(e1)^{α1} + q2 sig(e2)^{α2}``, ``s = e2 + z``;
* ``u = -φ - q1 sig(e1)^{α1} - q2 sig(e2)^{α2} - κ1 sgn_ω(s) - κ2 s``;

with the smoothed sign ``sgn_ω(s) = 2(1/(1+e^{-ωs}) - 1/2) = tanh(ωs/2)`` (computed as tanh:
no overflow). With ``d = 0`` this gives ``ṡ = -κ1 sgn_ω(s) - κ2 s``.

Integrator note: ``sig(e2)^{0.3}`` is not Lipschitz at ``e2 = 0``; adaptive solvers take
very small steps there. Use the fixed-step RK4 backend (default) for this controller;
the adaptive ``scipy`` backend is the accuracy reference for the fixed-time controller.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from flexjoint._math import sig, smooth_sign
from flexjoint.control.base import DEFAULT_SAMPLE_TIME, Controller, check_sample_time
from flexjoint.errors import check_in_range, check_positive, suggest_keywords

__all__ = ["FiniteTimeNTSMC"]


@suggest_keywords
@dataclass(frozen=True)
class FiniteTimeNTSMC(Controller):
    """Finite-time NTSMC (eq. 59) with the gains of eq. 60 as defaults.

    Parameters
    ----------
    q1, q2 : float
        Surface gains [1/s², 1/s] (> 0).
    alpha1, alpha2 : float
        Exponents in (0, 1).
    kappa1 : float
        Smoothed-switching gain [rad/s²] (> 0).
    kappa2 : float
        Linear reaching gain [1/s] (> 0).
    omega : float
        Slope of the smoothed sign [s/rad] (> 0; paper: 30).
    sample_time : float, default 5e-4
        Sample time of the digital controller [s] (zero-order hold, 2 kHz by default);
        ``0`` is the continuous-time idealisation.

    Raises
    ------
    InvalidParameterError
        A gain <= 0, an exponent outside (0, 1) or a negative ``sample_time``; an unknown
        keyword is refused with the closest valid one.

    See Also
    --------
    FixedTimeNTSMC : the paper's proposed controller.

    Notes
    -----
    One internal state per joint (the integral surface ``z``, ``z(0) = 0``): the
    simulator integrates it. Methods: :meth:`evaluate` (``u``, ``ż`` and ``s``),
    :meth:`sliding_surface`, :meth:`with_sample_time`.

    Examples
    --------
    >>> import flexjoint as fj
    >>> ctrl = fj.FiniteTimeNTSMC()          # the gains of eq. 60
    >>> ctrl.n_states, ctrl.q1, ctrl.omega
    (1, 70.0, 30.0)
    >>> out = ctrl.evaluate(0.0, e1=0.0, e2=0.0, phi=0.0, z=[0.0])
    >>> float(abs(out.u)), out.z_dot.tolist()  # at rest on the reference: no input
    (0.0, [0.0])
    """

    q1: float = 70.0
    q2: float = 90.0
    alpha1: float = 0.2
    alpha2: float = 0.3
    kappa1: float = 3.0
    kappa2: float = 1.0
    omega: float = 30.0
    sample_time: float = DEFAULT_SAMPLE_TIME

    n_states: ClassVar[int] = 1
    name: ClassVar[str] = "finite-time"

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "sample_time", check_sample_time(self.sample_time))
        for n in ("q1", "q2", "kappa1", "kappa2", "omega"):
            set_(self, n, check_positive(n, getattr(self, n)))
        for n in ("alpha1", "alpha2"):
            set_(self, n, check_in_range(n, getattr(self, n), 0.0, 1.0))

    def sliding_surface(self, e1, e2, z):
        """``s = e2 + z`` with ``z = ∫ (q1 sig(e1)^{α1} + q2 sig(e2)^{α2}) dt`` [rad/s].

        Parameters
        ----------
        e1 : array_like
            Tracking error [rad] (not used: ``s`` depends on it through ``z``).
        e2 : array_like
            Its rate [rad/s].
        z : array_like
            The integral state [rad/s].

        Returns
        -------
        numpy.ndarray
            ``s`` [rad/s].

        Examples
        --------
        >>> import flexjoint as fj
        >>> float(fj.FiniteTimeNTSMC().sliding_surface(0.1, 0.2, 0.05))
        0.25
        """
        return np.asarray(e2, dtype=float) + np.asarray(z, dtype=float)

    def _law(self, t, e1, e2, phi, z):
        """Eq. 59: ``u = −φ − w − κ1 sgn_ω(s) − κ2 s`` with ``w = ż``, ``s = e2 + z``."""
        w = self.q1 * sig(e1, self.alpha1) + self.q2 * sig(e2, self.alpha2)
        s = e2 + z[..., 0]
        u = -phi - w - self.kappa1 * smooth_sign(s, self.omega) - self.kappa2 * s
        return u, w[..., None], {"s": s}
