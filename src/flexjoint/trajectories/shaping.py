"""Input shaping of motor references: ZV, ZVD and EI shapers (beyond the paper).

A shaper is a train of impulses ``Σ A_i δ(t − t_i)`` (``Σ A_i = 1``, ``t_1 = 0``);
convolving a reference with it gives ``r_s(t) = Σ A_i r(t − t_i)``, which lasts
``t_f + t_n``. Because the residual transform of a reference,
``F(ω) = (1/Δ) ∫ r'(t) e^{−iωt} dt``, turns a delay into a phase factor,

    F_shaped(ω) = S(ω) · F_base(ω),   S(ω) = Σ A_i e^{−iω t_i},

exactly (a step has ``F_base = 1``). References: N. C. Singer and W. P. Seering,
"Preshaping command inputs to reduce system vibration", J. Dyn. Sys. Meas. Control 112
(1990) (ZV, ZVD); W. Singhose, W. Seering and N. Singer, "Residual vibration reduction
using vector diagrams to generate shaped inputs", J. Mech. Des. 116 (1994) and
W. Singhose et al., "Extra-insensitive input shapers for controlling flexible
spacecraft", J. Guid. Control Dyn. 19 (1996) (EI).

With ``K = exp(−ζπ/√(1−ζ²))`` and the damped half period ``T/2 = π/(ω√(1−ζ²))``:

* ZV:  A = [1, K]/(1+K),            t = [0, T/2]
* ZVD: A = [1, 2K, K²]/(1+K)²,      t = [0, T/2, T]
* EI (ζ = 0): A = [(1+V), 2(1−V), (1+V)]/4, t = [0, T/2, T]; the residual at the design
  frequency is exactly ``V`` (the tolerance) with zero slope there, and it vanishes at two
  frequencies around it. For ζ > 0 the EI impulses are obtained by solving these
  conditions numerically (Newton/fsolve from the undamped solution).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexjoint.errors import InvalidParameterError, InvalidTypeError, check_in_range, check_positive
from flexjoint.trajectories.base import Trajectory
from flexjoint.trajectories.polynomial import PolynomialTrajectory

__all__ = ["Shaper", "zv_shaper", "zvd_shaper", "ei_shaper", "make_shaper", "Step",
           "ShapedTrajectory", "SHAPER_NAMES"]

SHAPER_NAMES = ("zv", "zvd", "ei")


@dataclass(frozen=True)
class Shaper:
    """An impulse train ``Σ A_i δ(t − t_i)`` designed for frequency ``omega`` [rad/s].

    Attributes
    ----------
    name : str
        ``"zv"``, ``"zvd"`` or ``"ei"``.
    amplitudes : tuple of float
        Impulse amplitudes ``A_i`` (sum 1).
    times : tuple of float
        Impulse times ``t_i`` [s] (``t_1 = 0``, increasing).
    omega : float
        Design (undamped natural) frequency [rad/s].
    zeta : float
        Design damping ratio (0 for the paper's undamped joint).
    vtol : float or None
        EI residual tolerance (fraction), ``None`` for ZV/ZVD.
    """

    name: str
    amplitudes: tuple[float, ...]
    times: tuple[float, ...]
    omega: float
    zeta: float = 0.0
    vtol: float | None = None

    @property
    def duration(self) -> float:
        """Added duration ``t_n`` [s] (time of the last impulse)."""
        return float(self.times[-1])

    def transform(self, omega) -> np.ndarray:
        """``S(ω) = Σ A_i e^{−iω t_i}`` (complex, vectorised over ``omega`` [rad/s])."""
        w = np.asarray(omega, dtype=float)[..., None]
        a = np.asarray(self.amplitudes)
        t = np.asarray(self.times)
        return (a * np.exp(-1j * w * t)).sum(axis=-1)

    def percentage_vibration(self, omega, zeta: float = 0.0) -> np.ndarray:
        """Singer-Seering residual ratio ``V(ω, ζ)`` of the shaped *step* (fraction).

        ``V = e^{−ζω t_n} |Σ A_i e^{(ζω + iω_d) t_i}|`` with ``ω_d = ω√(1−ζ²)``: the
        residual amplitude after the shaped step relative to that of an unshaped step, for a
        plant of natural frequency ``omega`` [rad/s] and damping ratio ``zeta``, each
        measured at the end of its own command (the shaped one at ``t_n``, the unshaped one
        at 0: Singer & Seering's convention, used by the EI design). At equal absolute
        times the ratio is ``V·e^{ζω t_n}``. For ζ = 0 it equals ``|S(ω)|``.
        """
        zeta = check_in_range("zeta", zeta, 0.0, 1.0, lo_open=False)
        return _vib(np.asarray(self.amplitudes), np.asarray(self.times),
                    np.asarray(omega, dtype=float), zeta)

    def to_dict(self) -> dict:
        return {"name": self.name, "amplitudes": list(self.amplitudes),
                "times_s": list(self.times), "omega_rad_s": self.omega, "zeta": self.zeta,
                "vtol": self.vtol, "duration_s": self.duration}


def _vib(a, t, omega, zeta):
    w = np.asarray(omega, dtype=float)[..., None]
    wd = w * math.sqrt(1.0 - zeta**2)
    z = (a * np.exp((zeta * w + 1j * wd) * t)).sum(axis=-1)
    return np.exp(-zeta * w[..., 0] * t[-1]) * np.abs(z)


def _check(omega, zeta):
    omega = check_positive("omega", omega, unit="rad/s")
    zeta = check_in_range("zeta", zeta, 0.0, 1.0, lo_open=False,
                          hint="pass a damping ratio 0 <= zeta < 1")
    k = math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta**2))
    half = math.pi / (omega * math.sqrt(1.0 - zeta**2))
    return omega, zeta, k, half


def zv_shaper(omega: float, zeta: float = 0.0) -> Shaper:
    """Zero-vibration shaper (2 impulses, half a damped period long)."""
    omega, zeta, k, half = _check(omega, zeta)
    return Shaper("zv", (1.0 / (1.0 + k), k / (1.0 + k)), (0.0, half), omega, zeta)


def zvd_shaper(omega: float, zeta: float = 0.0) -> Shaper:
    """Zero-vibration-and-derivative shaper (3 impulses, one damped period long)."""
    omega, zeta, k, half = _check(omega, zeta)
    d = (1.0 + k) ** 2
    return Shaper("zvd", (1.0 / d, 2.0 * k / d, k * k / d), (0.0, half, 2.0 * half),
                  omega, zeta)


def ei_shaper(omega: float, zeta: float = 0.0, *, vtol: float = 0.05) -> Shaper:
    """Extra-insensitive shaper (3 impulses) with residual ``vtol`` at ``omega``.

    Exact closed form for ζ = 0; for ζ > 0 solved numerically from the EI conditions
    (V(ω) = vtol, dV/dω(ω) = 0, V = 0 at two frequencies bracketing ω).
    """
    omega, zeta, _k, half = _check(omega, zeta)
    vtol = check_in_range("vtol", vtol, 0.0, 1.0, hint="pass a tolerance such as 0.05 (5 %)")
    a0 = np.array([(1 + vtol) / 4, (1 - vtol) / 2, (1 + vtol) / 4])
    t0 = np.array([0.0, half, 2 * half])
    if zeta == 0.0:
        return Shaper("ei", tuple(float(v) for v in a0), tuple(float(v) for v in t0), omega,
                      0.0, vtol)
    from scipy.optimize import fsolve

    r = math.acos(-(1 - vtol) / (1 + vtol)) / math.pi  # undamped zeros at ω(1 ± (1 − r))

    def unpack(x):
        a = np.array([x[0], 1.0 - x[0] - x[1], x[1]])
        t = np.array([0.0, x[2] * half, x[3] * half])
        return a, t

    def eqs(x):
        a, t = unpack(x)
        res = []
        for w in (x[4] * omega, x[5] * omega):
            wd = w * math.sqrt(1 - zeta**2)
            z = (a * np.exp((zeta * w + 1j * wd) * t)).sum()
            res += [z.real, z.imag]
        h = 1e-6 * omega
        v0 = _vib(a, t, np.array(omega), zeta)
        dv = (_vib(a, t, np.array(omega + h), zeta) - _vib(a, t, np.array(omega - h), zeta))
        return [v0 - vtol, dv / (2 * h) * omega] + res

    x0 = [a0[0], a0[2], 1.0, 2.0, r, 2.0 - r]
    x, _info, ier, msg = fsolve(eqs, x0, full_output=True, xtol=1e-13)
    a, t = unpack(x)
    if ier != 1 or np.max(np.abs(eqs(x))) > 1e-9 or np.any(a <= 0) or np.any(np.diff(t) <= 0):
        raise InvalidParameterError(
            f"could not design a damped EI shaper for zeta={zeta!r}, vtol={vtol!r} ({msg}); "
            "use a smaller damping ratio or the ZVD shaper"
        )
    return Shaper("ei", tuple(float(v) for v in a), tuple(float(v) for v in t), omega, zeta,
                  vtol)


def make_shaper(name: str, omega: float, zeta: float = 0.0, *, vtol: float = 0.05) -> Shaper:
    """Shaper by name (``"zv"``, ``"zvd"``, ``"ei"``)."""
    if name == "zv":
        return zv_shaper(omega, zeta)
    if name == "zvd":
        return zvd_shaper(omega, zeta)
    if name == "ei":
        return ei_shaper(omega, zeta, vtol=vtol)
    raise InvalidParameterError(
        f"shaper must be one of {', '.join(SHAPER_NAMES)}, got {name!r}"
    )


class Step(Trajectory):
    """Ideal step from ``start`` to ``end`` at ``t = 0`` (duration 0; residual transform 1).

    Only meaningful as the base of a :class:`ShapedTrajectory` (a staircase); its
    derivatives are impulses and are reported as 0 (the ideal torque is unbounded).
    """

    max_order = 6

    def __init__(self, start: float = 0.0, end: float = 1.0):
        from flexjoint.errors import check_real

        self._start = check_real("start", start)
        self._end = check_real("end", end)

    @property
    def t_f(self) -> float:
        return 0.0

    @property
    def start(self) -> float:
        return self._start

    @property
    def end(self) -> float:
        return self._end

    def _evaluate_impl(self, t, order):
        out = np.zeros((order + 1, *np.shape(t)))
        out[0] = self._end
        return out

    def _residual_transform(self, omega) -> np.ndarray:
        return np.ones(np.shape(omega), dtype=complex)

    def __repr__(self) -> str:
        return f"Step(start={self._start!r}, end={self._end!r})"


def base_transform(base: Trajectory, omega) -> np.ndarray:
    """Exact normalised residual transform of a step, polynomial or self-describing plan."""
    if hasattr(base, "_residual_transform"):
        return np.asarray(base._residual_transform(omega))
    if isinstance(base, PolynomialTrajectory):
        from flexjoint._polyexp import poly_exp_integral

        c = base.coefficients
        return poly_exp_integral(c[1:] * np.arange(1, c.size),
                                 np.asarray(omega, dtype=float) * base.t_f)
    raise InvalidTypeError(
        f"no exact residual transform for {type(base).__name__}; shape a Step, a "
        "PolynomialTrajectory or a trajectory defining _residual_transform(omega)"
    )


class ShapedTrajectory(Trajectory):
    """``r_s(t) = Σ A_i r(t − t_i)``: a reference convolved with an input shaper.

    Parameters
    ----------
    base : Trajectory
        Step, polynomial plan (quintic, cubic, HOTP, ...) or any trajectory defining
        ``_residual_transform(omega)``.
    shaper : Shaper
        Impulse train; the shaped plan lasts ``base.t_f + shaper.duration`` [s].
    """

    def __init__(self, base: Trajectory, shaper: Shaper):
        if not isinstance(base, Trajectory):
            raise InvalidTypeError(f"base must be a Trajectory, got {type(base).__name__}")
        if not isinstance(shaper, Shaper):
            raise InvalidTypeError(
                f"shaper must be a Shaper, got {type(shaper).__name__}; use zv_shaper(omega)"
            )
        base_transform(base, 0.0)  # fail early if unsupported
        self.base = base
        self.shaper = shaper
        self.max_order = base.max_order
        self._tf = base.t_f + shaper.duration
        if self._tf <= 0.0:
            raise InvalidParameterError("shaped trajectory has zero duration; "
                                        "use a shaper with positive duration")

    @property
    def t_f(self) -> float:
        return self._tf

    @property
    def start(self) -> float:
        return self.base.start

    @property
    def end(self) -> float:
        return self.base.end

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """Times where the shaped plan may be non-smooth [s] (impulse times, their ends)."""
        pts = set(self.shaper.times) | {ti + self.base.t_f for ti in self.shaper.times}
        return tuple(sorted(pts))

    def _evaluate_impl(self, t, order):
        out = np.zeros((order + 1, *np.shape(t)))
        for a, ti in zip(self.shaper.amplitudes, self.shaper.times, strict=True):
            out = out + a * self.base.evaluate(t - ti, order)
        return out

    def _residual_transform(self, omega) -> np.ndarray:
        """``S(ω) F_base(ω)`` exactly (normalised by ``end − start``)."""
        return self.shaper.transform(omega) * base_transform(self.base, omega)

    def __repr__(self) -> str:
        return f"ShapedTrajectory(base={self.base!r}, shaper={self.shaper.name!r})"
