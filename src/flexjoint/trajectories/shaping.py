"""Input shaping of motor references: ZV, ZVD, EI, two-hump EI and SI shapers (beyond the paper).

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
  frequencies around it.
* two-hump EI (ζ = 0, Singhose, Porter, Tuttle & Singer 1997): 4 impulses at 0, T/2, T, 3T/2,
  V = 0 at the design frequency, two humps of height ``V`` and zeros outside them.
* SI (specified insensitivity): the shortest train of positive impulses with ``V <= Vtol``
  over a whole frequency band, by linear programming on a time grid.

For ζ > 0 the EI and two-hump EI conditions are solved numerically, once for ω = 1 (the
design depends on ω only through ω·t), by Newton's method from the undamped closed form with
continuation in ζ; ZV and ZVD keep their closed forms.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from flexjoint.errors import InvalidParameterError, InvalidTypeError, check_in_range, check_positive
from flexjoint.trajectories.base import Trajectory
from flexjoint.trajectories.polynomial import PolynomialTrajectory

__all__ = ["Shaper", "zv_shaper", "zvd_shaper", "ei_shaper", "two_hump_ei_shaper", "si_shaper",
           "make_shaper", "Step", "ShapedTrajectory", "SHAPER_NAMES"]

SHAPER_NAMES = ("zv", "zvd", "ei", "ei2", "si")


@dataclass(frozen=True)
class Shaper:
    """An impulse train ``Σ A_i δ(t − t_i)`` designed for frequency ``omega`` [rad/s].

    Attributes
    ----------
    name : str
        ``"zv"``, ``"zvd"``, ``"ei"``, ``"ei2"`` (two-hump EI) or ``"si"``
        (specified insensitivity).
    amplitudes : tuple of float
        Impulse amplitudes ``A_i`` (sum 1).
    times : tuple of float
        Impulse times ``t_i`` [s] (``t_1 = 0``, increasing).
    omega : float
        Design (undamped natural) frequency [rad/s].
    zeta : float
        Design damping ratio (0 for the paper's undamped joint).
    vtol : float or None
        EI/SI residual tolerance (fraction), ``None`` for ZV/ZVD.
    band : tuple of float or None
        ``(omega_lo, omega_hi)`` [rad/s] of an SI shaper, ``None`` otherwise.

    Notes
    -----
    Build one with :func:`zv_shaper`, :func:`zvd_shaper`, :func:`ei_shaper`,
    :func:`two_hump_ei_shaper`, :func:`si_shaper` or :func:`make_shaper`. Methods:
    ``duration`` (last impulse time [s]), ``transform(omega)`` (its residual transform),
    ``percentage_vibration(omega, zeta)`` (residual left of a step, fraction),
    ``to_dict()``.

    Examples
    --------
    >>> import flexjoint as fj
    >>> s = fj.zvd_shaper(3.873)
    >>> s.name, len(s.times), float(s.percentage_vibration(1.1 * 3.873)).__round__(4)
    ('zvd', 3, 0.0245)
    """

    name: str
    amplitudes: tuple[float, ...]
    times: tuple[float, ...]
    omega: float
    zeta: float = 0.0
    vtol: float | None = None
    band: tuple[float, float] | None = None

    @property
    def duration(self) -> float:
        """Added duration ``t_n`` [s] (time of the last impulse)."""
        return float(self.times[-1])

    def transform(self, omega) -> np.ndarray:
        """``S(ω) = Σ A_i e^{−iω t_i}`` (complex, vectorised over ``omega`` [rad/s]).

        Parameters
        ----------
        omega : float or array_like
            Frequencies [rad/s].

        Returns
        -------
        ndarray of complex
            ``S(ω)`` [-], the shape of ``omega``.

        Examples
        --------
        >>> import flexjoint as fj
        >>> w = fj.JointParams.paper().omega
        >>> bool(abs(fj.zv_shaper(w).transform(w)) < 1e-12)    # a zero at the design ω
        True
        """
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

        Parameters
        ----------
        omega : float or array_like
            Natural frequencies of the plant [rad/s].
        zeta : float
            Damping ratio of the plant, 0 <= zeta < 1.

        Returns
        -------
        ndarray
            ``V`` [-] (fraction), the shape of ``omega``.

        Examples
        --------
        >>> import flexjoint as fj
        >>> w = fj.JointParams.paper().omega
        >>> fj.zv_shaper(w).percentage_vibration([w, 1.2 * w]).round(4)   # +20 % ω: 31 %
        array([0.   , 0.309])
        """
        zeta = check_in_range("zeta", zeta, 0.0, 1.0, lo_open=False)
        return _vib(np.asarray(self.amplitudes), np.asarray(self.times),
                    np.asarray(omega, dtype=float), zeta)

    def to_dict(self) -> dict:
        """Plain-data form (JSON friendly; keys carry their units).

        Returns
        -------
        dict
            ``name``, ``amplitudes``, ``times_s``, ``omega_rad_s``, ``zeta``, ``vtol``,
            ``duration_s`` (and ``band_rad_s`` for a band design).

        Examples
        --------
        >>> import flexjoint as fj
        >>> d = fj.zv_shaper(fj.JointParams.paper().omega).to_dict()
        >>> d["name"], d["amplitudes"], round(d["duration_s"], 4)          # duration [s]
        ('zv', [0.5, 0.5], 0.8112)
        """
        return {"name": self.name, "amplitudes": list(self.amplitudes),
                "times_s": list(self.times), "omega_rad_s": self.omega, "zeta": self.zeta,
                "vtol": self.vtol, "duration_s": self.duration,
                **({} if self.band is None else {"band_rad_s": list(self.band)})}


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
    """Zero-vibration shaper (2 impulses, half a damped period long).

    Parameters
    ----------
    omega : float
        Design (undamped natural) frequency [rad/s], > 0 (the paper's joint:
        √(K/J_l) = 3.873 rad/s).
    zeta : float, default 0.0
        Design damping ratio, ``0 <= zeta < 1`` (0: the paper's undamped joint).

    Returns
    -------
    Shaper
        Amplitudes (sum 1) and times [s] of the impulses.

    Raises
    ------
    InvalidParameterError
        ``omega <= 0`` or ``zeta`` outside [0, 1).

    Examples
    --------
    >>> import flexjoint as fj
    >>> s = fj.zv_shaper(fj.JointParams.paper().omega)
    >>> s.amplitudes, round(s.duration, 4)        # duration [s] = π/ω
    ((0.5, 0.5), 0.8112)
    """
    omega, zeta, k, half = _check(omega, zeta)
    return Shaper("zv", (1.0 / (1.0 + k), k / (1.0 + k)), (0.0, half), omega, zeta)


def zvd_shaper(omega: float, zeta: float = 0.0) -> Shaper:
    """Zero-vibration-and-derivative shaper (3 impulses, one damped period long).

    Parameters
    ----------
    omega : float
        Design (undamped natural) frequency [rad/s], > 0 (the paper's joint:
        √(K/J_l) = 3.873 rad/s).
    zeta : float, default 0.0
        Design damping ratio, ``0 <= zeta < 1`` (0: the paper's undamped joint).

    Returns
    -------
    Shaper
        Amplitudes (sum 1) and times [s] of the impulses.

    Raises
    ------
    InvalidParameterError
        ``omega <= 0`` or ``zeta`` outside [0, 1).

    Examples
    --------
    >>> import flexjoint as fj
    >>> w = fj.JointParams.paper().omega          # rad/s
    >>> s = fj.zvd_shaper(w)
    >>> s.amplitudes, float(s.percentage_vibration(w))   # no residual at ω
    ((0.25, 0.5, 0.25), 0.0)
    """
    omega, zeta, k, half = _check(omega, zeta)
    d = (1.0 + k) ** 2
    return Shaper("zvd", (1.0 / d, 2.0 * k / d, k * k / d), (0.0, half, 2.0 * half),
                  omega, zeta)


# ---------------------------------------------------------------- damped EI / two-hump EI
# The designs are dimensionless: V depends on ω only through ω·t_i, so they are solved once at
# ω = 1 (times in units of 1/ω) and scaled. Root finding starts from the undamped closed form and
# follows the solution in ζ (continuation, adaptive step), which keeps Newton inside its basin.
_CONTINUATION_STEP = 0.02
_RESIDUAL_TOL = 1e-11


def _s(zeta: float) -> complex:
    return complex(zeta, math.sqrt(1.0 - zeta * zeta))


def _zero_eq(a, t, w, s, zeta):
    """Re/Im of the normalised residual vector at frequency ``w`` (V(w) = 0)."""
    z = (a * np.exp(s * w * t)).sum() * math.exp(-zeta * w * t[-1])
    return [z.real, z.imag]


def _hump_eq(a, t, w, s, zeta, vtol):
    """``V(w)² − vtol²`` and ``dV²/dw`` (a hump of height ``vtol`` at ``w``)."""
    e = np.exp(s * w * t)
    z = (a * e).sum()
    dz = (a * s * t * e).sum()
    env = math.exp(-2.0 * zeta * w * t[-1])
    z2 = z.real**2 + z.imag**2
    return [env * z2 - vtol**2,
            env * (-2.0 * zeta * t[-1] * z2 + 2.0 * (z.conjugate() * dz).real)]


def _ei_unpack(x):
    return np.array([x[0], 1.0 - x[0] - x[1], x[1]]), np.array([0.0, x[2], x[3]])


def _ei_equations(x, zeta, vtol):
    # unknowns: A1, A3, t2, t3, ω_lo, ω_hi (ω = 1). EI: hump V = vtol, V' = 0 at ω = 1 and
    # V = 0 at two frequencies bracketing it (Singhose et al. 1996).
    a, t = _ei_unpack(x)
    s = _s(zeta)
    return np.array(_hump_eq(a, t, 1.0, s, zeta, vtol) + _zero_eq(a, t, x[4], s, zeta)
                    + _zero_eq(a, t, x[5], s, zeta))


def _ei_start(vtol):
    r = math.acos(-(1 - vtol) / (1 + vtol)) / math.pi  # undamped zeros at ω(1 ± (1 − r))
    return np.array([(1 + vtol) / 4, (1 + vtol) / 4, math.pi, 2 * math.pi, r, 2.0 - r])


def _ei2_unpack(x):
    return (np.array([x[0], x[1], x[2], 1.0 - x[0] - x[1] - x[2]]),
            np.array([0.0, x[3], x[4], x[5]]))


def _ei2_equations(x, zeta, vtol):
    # unknowns: A1, A2, A3, t2, t3, t4, hump frequencies ω_h1, ω_h2, outer zeros ω_z1, ω_z2.
    # Two-hump EI: V = 0 at ω = 1, humps V = vtol (V' = 0) either side, zeros outside them.
    a, t = _ei2_unpack(x)
    s = _s(zeta)
    return np.array(_zero_eq(a, t, 1.0, s, zeta) + _hump_eq(a, t, x[6], s, zeta, vtol)
                    + _hump_eq(a, t, x[7], s, zeta, vtol) + _zero_eq(a, t, x[8], s, zeta)
                    + _zero_eq(a, t, x[9], s, zeta))


def _ei2_start(vtol):
    # Singhose, Porter, Tuttle & Singer (1997): undamped two-hump EI, times 0, T/2, T, 3T/2.
    v = vtol
    big_x = (v * v * (math.sqrt(1.0 - v * v) + 1.0)) ** (1.0 / 3.0)
    a1 = (3 * big_x**2 + 2 * big_x + 3 * v * v) / (16 * big_x)
    a2 = 0.5 - a1
    # |S| ∝ |2A1 cos 3θ + 2A2 cos θ|, θ = πω/2: humps and outer zeros in closed form
    th_h = math.asin(math.sqrt((3.0 + a2 / (3.0 * a1)) / 4.0))
    th_z = math.acos(math.sqrt((3.0 - a2 / a1) / 4.0))
    wh, wz = 2 * th_h / math.pi, 2 * th_z / math.pi
    return np.array([a1, a2, a2, math.pi, 2 * math.pi, 3 * math.pi, wh, 2 - wh, wz, 2 - wz])


_DESIGNS = {"ei": (_ei_equations, _ei_start, _ei_unpack),
            "ei2": (_ei2_equations, _ei2_start, _ei2_unpack)}


def _admissible(a, t):
    return bool(np.all(a > 0) and np.all(np.diff(t) > 0))


@functools.lru_cache(maxsize=512)
def _design_normalised(kind: str, zeta: float, vtol: float):
    """Impulses (amplitudes, times at ω = 1) of the ``kind`` shaper, or a reason string."""
    from scipy.optimize import root

    eqs, start, unpack = _DESIGNS[kind]
    x = start(vtol)
    z, step = 0.0, _CONTINUATION_STEP
    while z < zeta:
        z_next = min(zeta, z + step)
        with np.errstate(over="ignore", invalid="ignore"):
            sol = root(eqs, x, args=(z_next, vtol), method="hybr", options={"xtol": 1e-14})
            err = float(np.max(np.abs(sol.fun))) if np.all(np.isfinite(sol.fun)) else np.inf
        if err <= _RESIDUAL_TOL and _admissible(*unpack(sol.x)):
            x, z = sol.x, z_next
            step = min(_CONTINUATION_STEP, 2.0 * step)
        else:
            step /= 2.0
            if step < 1e-4:
                return f"the design branch ends near zeta = {z:.4g}"
    a, t = unpack(x)
    return tuple(float(v) for v in a / a.sum()), tuple(float(v) for v in t)


def _designed(kind, label, omega, zeta, vtol):
    out = _design_normalised(kind, zeta, vtol)
    if isinstance(out, str):
        raise InvalidParameterError(
            f"could not design a damped {label} shaper for zeta={zeta!r}, vtol={vtol!r} "
            f"({out}); designs are guaranteed for {_GUARANTEE[kind]}; use a smaller vtol, "
            "si_shaper for a frequency band, or the ZVD shaper"
        )
    a, t = out
    return Shaper(kind, a, tuple(ti / omega for ti in t), omega, zeta, vtol)


_GUARANTEE = {"ei": "0 <= zeta <= 0.4 with vtol <= 0.2",
              "ei2": "0 <= zeta <= 0.4 with vtol <= 0.05 (zeta <= 0.2 with vtol <= 0.2)"}


def ei_shaper(omega: float, zeta: float = 0.0, *, vtol: float = 0.05) -> Shaper:
    """Extra-insensitive shaper (3 impulses) with residual ``vtol`` at ``omega``.

    Parameters
    ----------
    omega : float
        Design (undamped natural) frequency [rad/s].
    zeta : float, optional
        Design damping ratio, ``0 <= zeta < 1``.
    vtol : float, optional
        Residual tolerance (fraction) at ``omega``, ``0 < vtol < 1``.

    Returns
    -------
    Shaper
        Impulses with ``V(omega, zeta) = vtol``, ``dV/dω = 0`` there (a hump) and
        ``V = 0`` at two frequencies bracketing ``omega``.

    Raises
    ------
    InvalidParameterError
        On bad input, or if the design branch ends (it does not for
        ``zeta <= 0.4``, ``vtol <= 0.2``).

    Notes
    -----
    Exact closed form for ζ = 0. For ζ > 0 the conditions are solved at ω = 1 by Newton's
    method, starting from the closed form and continuing in ζ (steps ≤ 0.02), then scaled
    by ``1/omega``: the design does not depend on the frequency.

    Examples
    --------
    >>> import flexjoint as fj
    >>> s = fj.ei_shaper(3.873, vtol=0.05)
    >>> s.amplitudes                               # (1 + V)/4, (1 − V)/2, (1 + V)/4
    (0.2625, 0.475, 0.2625)
    """
    omega, zeta, _k, half = _check(omega, zeta)
    vtol = check_in_range("vtol", vtol, 0.0, 1.0, hint="pass a tolerance such as 0.05 (5 %)")
    if zeta == 0.0:
        a0 = ((1 + vtol) / 4, (1 - vtol) / 2, (1 + vtol) / 4)
        return Shaper("ei", a0, (0.0, half, 2 * half), omega, 0.0, vtol)
    return _designed("ei", "EI", omega, zeta, vtol)


def two_hump_ei_shaper(omega: float, zeta: float = 0.0, *, vtol: float = 0.05) -> Shaper:
    """Two-hump extra-insensitive shaper (4 impulses, 1.5 damped periods for ζ = 0).

    Parameters
    ----------
    omega : float
        Design (undamped natural) frequency [rad/s].
    zeta : float, optional
        Design damping ratio, ``0 <= zeta < 1``.
    vtol : float, optional
        Height of the two humps (fraction), ``0 < vtol < 1``.

    Returns
    -------
    Shaper
        Impulses with ``V = 0`` at ``omega``, two humps ``V = vtol`` (zero slope) either
        side and ``V = 0`` at two frequencies outside the humps: ``V <= vtol`` over a band
        about twice as wide as the EI shaper's.

    Raises
    ------
    InvalidParameterError
        On bad input, or if the design branch ends (it does not for ``zeta <= 0.4`` with
        ``vtol <= 0.05``, nor for ``zeta <= 0.2`` with ``vtol <= 0.2``; beyond, the upper
        zero of V moves to infinity: use :func:`si_shaper`).

    Notes
    -----
    ζ = 0: closed form of Singhose, Porter, Tuttle and Singer, "Vibration reduction using
    multi-hump input shapers", J. Dyn. Sys. Meas. Control 119 (1997). ζ > 0: Newton's
    method with continuation in ζ from that solution, as in :func:`ei_shaper`.

    Examples
    --------
    >>> import flexjoint as fj
    >>> s = fj.two_hump_ei_shaper(fj.JointParams.paper().omega)
    >>> s.name, len(s.times), round(s.duration, 4)         # 1.5 periods of 1.62 s [s]
    ('ei2', 4, 2.4335)
    """
    omega, zeta, _k, _half = _check(omega, zeta)
    vtol = check_in_range("vtol", vtol, 0.0, 1.0, hint="pass a tolerance such as 0.05 (5 %)")
    if zeta == 0.0:
        x = _ei2_start(vtol)
        a, t = _ei2_unpack(x)
        return Shaper("ei2", tuple(float(v) for v in a), tuple(float(v) / omega for v in t),
                      omega, 0.0, vtol)
    return _designed("ei2", "two-hump EI", omega, zeta, vtol)


# ---------------------------------------------------------------- specified insensitivity
_SI_TIME_STEPS = 8       # grid steps per half damped period at the band's top frequency
_SI_ANGLES = 16          # polygon sides approximating |z| <= c (inner margin cos(π/16))
_SI_MAX_RATIO = 20.0     # largest ω_hi/ω_lo accepted


def _si_lp(n, dt, w, zeta, c):
    """Min over A >= 0, ΣA = 1 of max_{ω∈w, k} Re(e^{-iφ_k} V-vector); None if LP fails."""
    from scipy.optimize import linprog

    t = np.arange(n + 1) * dt
    s = _s(zeta)
    m = (np.exp(np.outer(w, t) * s) * np.exp(-zeta * w * t[-1])[:, None])  # (nw, n+1)
    phi = np.arange(_SI_ANGLES) * (2 * math.pi / _SI_ANGLES)
    rows = (m[:, None, :] * np.exp(-1j * phi)[None, :, None]).real.reshape(-1, n + 1)
    # variables (A_0..A_n, u): minimise u subject to rows·A − u <= 0
    a_ub = np.hstack([rows, -np.ones((rows.shape[0], 1))])
    a_eq = np.hstack([np.ones((1, n + 1)), np.zeros((1, 1))])
    cost = np.zeros(n + 2)
    cost[-1] = 1.0
    res = linprog(cost, A_ub=a_ub, b_ub=np.zeros(rows.shape[0]), A_eq=a_eq, b_eq=[1.0],
                  bounds=[(0, None)] * (n + 1) + [(None, None)], method="highs")
    if res.status != 0:
        return None
    return res.x[:-1], t, float(res.x[-1]) <= c


def si_shaper(band, zeta: float = 0.0, *, vtol: float = 0.05) -> Shaper:
    """Specified-insensitivity shaper: ``V(ω, ζ) <= vtol`` for every ω in ``band``.

    Parameters
    ----------
    band : tuple of float
        ``(omega_lo, omega_hi)`` [rad/s], ``0 < omega_lo < omega_hi <= 20 omega_lo``.
    zeta : float, optional
        Damping ratio of the plant, ``0 <= zeta < 1``.
    vtol : float, optional
        Largest residual ratio allowed in the band (fraction), ``0 < vtol < 1``.

    Returns
    -------
    Shaper
        Positive impulses on a time grid, with the shortest duration (to one grid step,
        1/8 of the half damped period at ``omega_hi``) for which a solution exists;
        ``omega`` is the band centre and ``band`` the band.

    Raises
    ------
    InvalidParameterError
        On a bad band, damping ratio or tolerance.

    Notes
    -----
    For impulse times on a grid the constraint ``|Σ A_i e^{(ζω + iω_d) t_i}| e^{−ζωt_n} <=
    vtol`` is convex in the amplitudes; with the modulus bounded by 16 half-planes
    (a polygon inside the circle) it is a linear programme (scipy's HiGHS), solved for
    increasing durations (doubling, then bisection). The frequencies of the band where V is
    largest are added until ``V <= vtol`` holds on a fine grid (cutting planes). See
    W. Singhose, W. Seering and N. Singer, "Input shaping for vibration reduction with
    specified insensitivity to modeling errors", Japan-USA Symp. on Flexible Automation
    (1996).

    Examples
    --------
    >>> import flexjoint as fj
    >>> w = fj.JointParams.paper().omega
    >>> s = fj.si_shaper((0.8 * w, 1.2 * w))                # ±20 % about ω [rad/s]
    >>> s.name, len(s.times), round(s.duration, 4)
    ('si', 5, 1.6899)
    >>> bool(s.percentage_vibration(w) <= 0.05)
    True
    """
    try:
        lo, hi = band
    except (TypeError, ValueError):
        raise InvalidParameterError(
            f"band must be a pair (omega_lo, omega_hi) in rad/s, got {band!r}"
        ) from None
    lo = check_positive("band[0] (omega_lo)", lo, unit="rad/s")
    hi = check_positive("band[1] (omega_hi)", hi, unit="rad/s")
    if not lo < hi <= _SI_MAX_RATIO * lo:
        raise InvalidParameterError(
            f"band must satisfy omega_lo < omega_hi <= {_SI_MAX_RATIO:g}*omega_lo, got "
            f"({lo!r}, {hi!r}) rad/s; pass an increasing band at most {_SI_MAX_RATIO:g}x wide"
        )
    omega = 0.5 * (lo + hi)
    omega, zeta, _k, _half = _check(omega, zeta)
    vtol = check_in_range("vtol", vtol, 0.0, 1.0, hint="pass a tolerance such as 0.05 (5 %)")
    a, t = _si_design(lo / omega, hi / omega, zeta, vtol)
    return Shaper("si", a, tuple(ti / omega for ti in t), omega, zeta, vtol, band=(lo, hi))


@functools.lru_cache(maxsize=128)
def _si_design(lo, hi, zeta, vtol):
    c = vtol * math.cos(math.pi / _SI_ANGLES) * (1.0 - 1e-9)
    dt = math.pi / (hi * math.sqrt(1.0 - zeta * zeta)) / _SI_TIME_STEPS
    w = np.linspace(lo, hi, 41)
    fine = np.linspace(lo, hi, 4001)

    def feasible(n):
        out = _si_lp(n, dt, w, zeta, c)
        return out if out is not None and out[2] else None

    for _ in range(50):  # cutting planes: add the worst frequency until V <= vtol everywhere
        n_ok = _SI_TIME_STEPS  # a ZV-length shaper at omega_hi
        while feasible(n_ok) is None:
            n_ok *= 2
            if n_ok > 64 * _SI_TIME_STEPS * _SI_MAX_RATIO:  # pragma: no cover - guard
                raise InvalidParameterError(
                    f"could not design an SI shaper for band ({lo}, {hi})*omega, "
                    f"zeta={zeta!r}, vtol={vtol!r}; widen vtol or narrow the band")
        n_bad = n_ok // 2 if n_ok > _SI_TIME_STEPS else 0
        while n_ok - n_bad > 1:
            mid = (n_ok + n_bad) // 2
            if feasible(mid) is None:
                n_bad = mid
            else:
                n_ok = mid
        a, t, _ = feasible(n_ok)
        keep = a > 1e-12 * a.max()
        a, t = a[keep] / a[keep].sum(), t[keep]
        t = t - t[0]
        v = _vib(a, t, fine, zeta)
        if v.max() <= vtol:
            return tuple(float(x) for x in a), tuple(float(x) for x in t)
        w = np.sort(np.append(w, fine[np.argmax(v)]))
    raise InvalidParameterError(  # pragma: no cover - guard
        f"could not design an SI shaper for zeta={zeta!r}, vtol={vtol!r}; widen vtol")


def make_shaper(name: str, omega: float, zeta: float = 0.0, *, vtol: float = 0.05,
                band=None) -> Shaper:
    """Shaper by name.

    Parameters
    ----------
    name : {"zv", "zvd", "ei", "ei2", "si"}
        ZV, ZVD, EI, two-hump EI or specified-insensitivity shaper.
    omega : float
        Design frequency [rad/s] (ignored by ``"si"`` when ``band`` is given).
    zeta : float, optional
        Design damping ratio.
    vtol : float, optional
        Tolerance of the EI, two-hump EI and SI shapers (fraction).
    band : tuple of float, optional
        ``(omega_lo, omega_hi)`` [rad/s] of the SI shaper; default ``omega·(0.8, 1.2)``.

    Returns
    -------
    Shaper
        The designed shaper.
    """
    if name == "zv":
        return zv_shaper(omega, zeta)
    if name == "zvd":
        return zvd_shaper(omega, zeta)
    if name == "ei":
        return ei_shaper(omega, zeta, vtol=vtol)
    if name == "ei2":
        return two_hump_ei_shaper(omega, zeta, vtol=vtol)
    if name == "si":
        if band is None:
            omega = check_positive("omega", omega, unit="rad/s")
            band = (0.8 * omega, 1.2 * omega)
        return si_shaper(band, zeta, vtol=vtol)
    raise InvalidParameterError(
        f"shaper must be one of {', '.join(SHAPER_NAMES)}, got {name!r}"
    )


class Step(Trajectory):
    """Ideal step from ``start`` to ``end`` at ``t = 0`` (duration 0; residual transform 1).

    Only meaningful as the base of a :class:`ShapedTrajectory` (a staircase); its
    derivatives are impulses and are reported as 0 (the ideal torque is unbounded).

    Parameters
    ----------
    start, end : float
        Angle before and after the step [rad].

    Raises
    ------
    InvalidParameterError
        A non-finite angle.

    Examples
    --------
    >>> import flexjoint as fj
    >>> staircase = fj.ShapedTrajectory(fj.Step(0.0, 1.0), fj.zv_shaper(3.873))
    >>> [float(staircase(t)) for t in (0.1, 1.0)]     # rad: half the move, then all of it
    [0.5, 1.0]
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

    Raises
    ------
    InvalidTypeError
        ``base`` is not a Trajectory or ``shaper`` not a Shaper.
    InvalidParameterError
        ``base`` has no closed-form residual transform, or the shaped plan lasts 0 s.

    Examples
    --------
    A quintic shaped by a ZVD shaper for the paper's joint (same move, one damped period
    longer):

    >>> import flexjoint as fj
    >>> w = fj.JointParams.paper().omega
    >>> plan = fj.ShapedTrajectory(fj.quintic(2.0, 0.0, 1.0), fj.zvd_shaper(w))
    >>> round(plan.t_f, 4)                              # s
    3.6223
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
