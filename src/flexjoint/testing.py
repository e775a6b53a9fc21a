"""Independent reference implementations for cross-checks (tests, benchmarks).

:func:`plain_closed_loop` is the single-joint closed loop written again in plain Python with the
``math`` module — plant eq. 2, errors eq. 3 and 5, the fixed-time law eq. 49-54 or the
finite-time law eq. 59 — sharing no code with the numpy or compiled paths of the library. The
tests integrate it with scipy at tight tolerances as the reference the library's solvers are
judged against; the benchmarks hand it to the peers (scipy's ``solve_ivp``, python-control) as the
fair fast-Python right-hand side.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from flexjoint.control.finite_time import FiniteTimeNTSMC
from flexjoint.control.fixed_time import FixedTimeNTSMC
from flexjoint.errors import InvalidParameterError
from flexjoint.models.params import JointParams
from flexjoint.trajectories.polynomial import PolynomialTrajectory

__all__ = ["plain_closed_loop", "continuous"]


def plain_closed_loop(params: JointParams, controller, reference: PolynomialTrajectory
                      ) -> tuple[Callable, Callable]:
    """``(rhs(t, y) -> list, reference(t) -> (r, ṙ, r̈))`` of the closed loop, plain Python.

    Parameters
    ----------
    params : JointParams
        Plant and controller model (the same: no model mismatch) [SI].
    controller : FixedTimeNTSMC or FiniteTimeNTSMC
        The law; state ``y`` is ``(η, η̇, ϑ, ϑ̇)`` (fixed-time) or ``(η, η̇, ϑ, ϑ̇, z)``
        (finite-time) [rad, rad/s].
    reference : PolynomialTrajectory
        The motor reference (HOTP, quintic, cubic): held at ``start`` before 0 and at ``end``
        after ``t_f``; no gravity compensation, no disturbance.
    """
    if not isinstance(params, JointParams):
        raise InvalidParameterError(f"params must be a JointParams, got {type(params).__name__}")
    if not isinstance(reference, PolynomialTrajectory):
        raise InvalidParameterError(
            f"reference must be a PolynomialTrajectory (HOTP, quintic, cubic), got "
            f"{type(reference).__name__}")
    K, J_m, J_l, Mgl = params.K, params.J_m, params.J_l, params.Mgl
    c = [float(v) for v in reference.coefficients]
    d1 = [k * c[k] for k in range(1, len(c))]
    d2 = [k * d1[k] for k in range(1, len(d1))]
    t_f, s0, s1 = reference.t_f, reference.start, reference.end
    amp = s1 - s0

    def horner(cs, x):
        acc = 0.0
        for v in reversed(cs):
            acc = acc * x + v
        return acc

    def ref(t):
        if t < 0.0:
            return s0, 0.0, 0.0
        if t > t_f:
            return s1, 0.0, 0.0
        x = t / t_f
        return s0 + amp * horner(c, x), amp * horner(d1, x) / t_f, amp * horner(d2, x) / t_f**2

    def sig(x, q):
        return math.copysign(abs(x) ** q, x) if x != 0.0 else 0.0

    if isinstance(controller, FixedTimeNTSMC):
        al, xi, al_s = controller.alpha, controller.xi, controller.alpha_s
        a, b = controller.fe1_coefficients
        cc, ks, lxi = controller.c, controller.k_s, math.log(controller.xi)

        def rhs(t, y):
            x1, x2, x3, x4 = y
            r, rd, rdd = ref(t)
            e1 = r - x3
            e2 = rd - x4
            sp = K * (x3 - x1)
            phi = K / J_m * (x3 - x1) + rdd
            ae = abs(e1)
            if ae <= xi:
                xp = xi**ae
                f = a * sig(e1, 2 - al) + b * e1 * xp
                fp = a * (2 - al) * ae ** (1 - al) + b * xp * (1 + ae * lxi)
            else:
                f = sig(e1, 1 - al)
                fp = (1 - al) * ae ** (-al)
            s = e2 + cc * (f + sig(e1, 1 + al))
            u = (-phi - cc * (fp + (1 + al) * ae**al) * e2
                 - ks * (sig(s, 1 + al_s) + sig(s, 1 - al_s)))
            tau = -J_m * u
            return [x2, (sp - Mgl * math.sin(x1)) / J_l, x4, (tau - sp) / J_m]
    elif isinstance(controller, FiniteTimeNTSMC):
        q1, q2, a1, a2 = controller.q1, controller.q2, controller.alpha1, controller.alpha2
        k1, k2, om = controller.kappa1, controller.kappa2, controller.omega

        def rhs(t, y):
            x1, x2, x3, x4, z = y
            r, rd, rdd = ref(t)
            e1 = r - x3
            e2 = rd - x4
            sp = K * (x3 - x1)
            phi = K / J_m * (x3 - x1) + rdd
            zd = q1 * sig(e1, a1) + q2 * sig(e2, a2)
            s = e2 + z
            u = -phi - zd - k1 * math.tanh(0.5 * om * s) - k2 * s
            tau = -J_m * u
            return [x2, (sp - Mgl * math.sin(x1)) / J_l, x4, (tau - sp) / J_m, zd]
    else:
        raise InvalidParameterError(
            f"controller must be a FixedTimeNTSMC or FiniteTimeNTSMC, got "
            f"{type(controller).__name__}")
    return rhs, ref


def continuous(cls):
    """A constructor of controller class ``cls`` whose default is the continuous idealisation
    (``sample_time=0``) instead of the 2 kHz digital controller: for tests of the
    continuous-time theory and its integrators (``continuous(FixedTimeNTSMC)(T_s=1.0)``;
    an explicit ``sample_time=`` still wins). ``make.cls`` is the class itself."""
    def make(*args, **kw):
        return cls(*args, **{"sample_time": 0.0, **kw})

    make.cls = cls
    return make
