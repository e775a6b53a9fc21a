"""The one parameter sampler of the studies (Monte Carlo, random sweep designs, batches).

Every random design of flexjoint draws through :func:`draw`: one block of uniforms
``u = rng.random((size, p))`` (row ``i`` = sample ``i``, column ``j`` = parameter ``j`` in
the order given), each column mapped through the inverse CDF of its distribution. So

* a sample depends only on the generator's stream and the parameter order, never on
  which other distributions are drawn (a uniform column is exactly
  ``numpy.random.Generator.uniform``: ``lo + (hi - lo) * u``);
* the normal distribution is *truncated* (inverse CDF restricted to ``[-k σ, k σ]``):
  no mass piles up at the bounds, unlike clipping.

Distributions (:func:`parse_distribution` reads the CLI spelling):

=========================  ==========================================================
``uniform:LO:HI``          :class:`Uniform` on ``[LO, HI)``
``normal:MEAN:SD[:K]``     :class:`Normal`, truncated at ``MEAN ± K·SD`` (default K 3)
``loguniform:LO:HI``       :class:`LogUniform`, ``0 < LO < HI``
=========================  ==========================================================

:func:`sample_parameters` (public as ``flexjoint.sample_parameters``) is the perturbed-plant
sampler of the batch studies (its :class:`ParameterSample` feeds ``flexjoint.simulate`` a
sequence of plants) built on the same :func:`draw`; its draw order
is unchanged (one ``(n, 4)`` block for K, J_m, J_l, Mgl, then ``n`` values of ``e1(0)``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from flexjoint.errors import (
    InvalidParameterError,
    InvalidTypeError,
    check_bounds,
    check_in_range,
    check_int,
    check_positive,
    check_real,
)
from flexjoint.models.params import JointParams

__all__ = [
    "Uniform",
    "Normal",
    "LogUniform",
    "Distribution",
    "parse_distribution",
    "relative",
    "draw",
    "sample_parameters",
    "ParameterSample",
    "PARAMETER_NAMES",
]

#: the perturbable plant parameters, in draw order
PARAMETER_NAMES = ("K", "J_m", "J_l", "Mgl")


@dataclass(frozen=True)
class Uniform:
    """Uniform on ``[lo, hi)`` (``lo == hi`` is a constant)."""

    lo: float
    hi: float

    def __post_init__(self) -> None:
        lo, hi = check_real("uniform LO", self.lo), check_real("uniform HI", self.hi)
        if hi < lo:
            raise InvalidParameterError(
                f"uniform distribution needs LO <= HI, got LO={lo!r}, HI={hi!r}; swap them")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """Inverse CDF (exactly ``Generator.uniform``'s ``lo + (hi - lo) * u``)."""
        return self.lo + (self.hi - self.lo) * u

    @property
    def mean(self) -> float:
        return 0.5 * (self.lo + self.hi)

    @property
    def std(self) -> float:
        return (self.hi - self.lo) / math.sqrt(12.0)

    def spec(self) -> str:
        return f"uniform:{self.lo!r}:{self.hi!r}"


@dataclass(frozen=True)
class Normal:
    """Normal ``N(mean, sd²)`` truncated at ``mean ± truncate·sd`` (inverse-CDF sampling)."""

    mean: float
    sd: float
    truncate: float = 3.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "mean", check_real("normal MEAN", self.mean))
        sd = check_real("normal SD", self.sd)
        if sd < 0:
            raise InvalidParameterError(f"normal SD must be >= 0, got {sd!r}")
        object.__setattr__(self, "sd", sd)
        object.__setattr__(self, "truncate", check_positive("normal truncation K", self.truncate))

    def ppf(self, u: np.ndarray) -> np.ndarray:
        from scipy.special import ndtr, ndtri

        lo = ndtr(-self.truncate)
        return self.mean + self.sd * ndtri(lo + (1.0 - 2.0 * lo) * u)

    @property
    def std(self) -> float:
        """Standard deviation of the truncated normal."""
        from scipy.stats import truncnorm

        return float(self.sd * truncnorm.std(-self.truncate, self.truncate))

    def spec(self) -> str:
        return f"normal:{self.mean!r}:{self.sd!r}:{self.truncate!r}"


@dataclass(frozen=True)
class LogUniform:
    """``exp(U(log lo, log hi))``, ``0 < lo <= hi``."""

    lo: float
    hi: float

    def __post_init__(self) -> None:
        lo = check_positive("loguniform LO", self.lo)
        hi = check_positive("loguniform HI", self.hi)
        if hi < lo:
            raise InvalidParameterError(
                f"loguniform distribution needs LO <= HI, got LO={lo!r}, HI={hi!r}")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    def ppf(self, u: np.ndarray) -> np.ndarray:
        a, b = math.log(self.lo), math.log(self.hi)
        return np.exp(a + (b - a) * u)

    def spec(self) -> str:
        return f"loguniform:{self.lo!r}:{self.hi!r}"


Distribution = Uniform | Normal | LogUniform
_KINDS = {"uniform": (Uniform, 2, 2), "normal": (Normal, 2, 3), "loguniform": (LogUniform, 2, 2)}


def parse_distribution(text: str) -> Distribution:
    """``"uniform:6:10"`` -> ``Uniform(6, 10)`` (see the module table for the spellings)."""
    if not isinstance(text, str):
        raise InvalidTypeError(f"a distribution is a string like 'uniform:6:10', got {text!r}")
    kind, *args = text.strip().split(":")
    if kind not in _KINDS:
        raise InvalidParameterError(
            f"unknown distribution {kind!r} in {text!r}; use uniform:LO:HI, "
            "normal:MEAN:SD[:K] or loguniform:LO:HI")
    cls, lo, hi = _KINDS[kind]
    if not lo <= len(args) <= hi:
        raise InvalidParameterError(
            f"{kind} takes {lo}{'' if lo == hi else f' or {hi}'} numbers after the name, got "
            f"{text!r}; e.g. {'normal:120:5' if kind == 'normal' else kind + ':6:10'}")
    vals = []
    for a in args:
        try:
            v = float(a)
        except ValueError:
            raise InvalidParameterError(f"{a!r} in {text!r} is not a number") from None
        if not math.isfinite(v):
            raise InvalidParameterError(f"{a!r} in {text!r} is not finite")
        vals.append(v)
    return cls(*vals)


def relative(spread: float, distribution: str = "uniform") -> Distribution:
    """Relative factor around 1: ``U(1 − s, 1 + s)`` or ``N(1, (s/2)²)`` truncated at ±3σ."""
    s = check_in_range("spread", spread, 0.0, 1.0, lo_open=False,
                       hint="pass a relative spread such as 0.2")
    if distribution == "uniform":
        return Uniform(1.0 - s, 1.0 + s)
    if distribution == "normal":
        return Normal(1.0, s / 2.0, 3.0)
    raise InvalidParameterError(
        f"distribution must be 'uniform' or 'normal', got {distribution!r}")


def draw(specs: Mapping[str, Distribution], rng: np.random.Generator, size: int
         ) -> dict[str, np.ndarray]:
    """Draw ``size`` samples of every parameter of ``specs`` (in its order) from ``rng``.

    One uniform block ``rng.random((size, len(specs)))`` is drawn; column ``j`` goes
    through the inverse CDF of the ``j``-th distribution. Returns ``{name: (size,)}``.
    """
    if not isinstance(rng, np.random.Generator):
        raise InvalidTypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    size = check_int("size", size, minimum=0)
    names = list(specs)
    if not names:
        return {}
    u = rng.random((size, len(names)))
    out = {}
    for j, name in enumerate(names):
        dist = specs[name]
        if not hasattr(dist, "ppf"):
            raise InvalidTypeError(f"specs[{name!r}] is not a distribution: {dist!r}")
        out[name] = np.ascontiguousarray(dist.ppf(u[:, j]), dtype=float)
    return out


_DEG15 = math.radians(15.0)


@dataclass(frozen=True, eq=False)
class ParameterSample:
    """Perturbed plants and initial tracking errors drawn by :func:`sample_parameters`.

    Attributes
    ----------
    params : tuple of JointParams
        One plant per run (pass ``list(sample.params)`` to :func:`flexjoint.simulate`).
    e1_0 : ndarray (B,)
        Initial motor tracking error ``e1(0)`` [rad].
    nominal : JointParams
    spread : float
        Relative half-width of the uniform perturbation of K, J_l, J_m, Mgl.
    e1_0_range_rad : (float, float)
    seed : int or None
        The seed used (None when a Generator was passed: record its seed yourself).
    """

    params: tuple[JointParams, ...]
    e1_0: np.ndarray
    nominal: JointParams
    spread: float
    e1_0_range_rad: tuple[float, float]
    seed: int | None

    def __len__(self) -> int:
        return len(self.params)

    def arrays(self) -> dict[str, np.ndarray]:
        """``{"K", "J_m", "J_l", "Mgl", "e1_0_rad"}`` as arrays (B,)."""
        out = {n: np.array([getattr(p, n) for p in self.params]) for n in
               ("K", "J_m", "J_l", "Mgl")}
        out["e1_0_rad"] = self.e1_0.copy()
        return out

    def to_dict(self) -> dict[str, Any]:
        a = self.arrays()
        return {"n": len(self), "nominal": self.nominal.to_dict(), "spread": self.spread,
                "e1_0_range_rad": list(self.e1_0_range_rad), "seed": self.seed,
                **{k: v.tolist() for k, v in a.items()}}


#: memory per sample of :func:`sample_parameters` (one JointParams object and its draws)
_SAMPLE_BYTES = 600


def _check_sample_memory(n: int) -> None:
    """Refuse, by estimate and before allocating, a draw larger than half the RAM."""
    from flexjoint.studies.budget import BudgetExceededError, format_bytes, machine_memory

    limit = machine_memory() // 2
    need = n * _SAMPLE_BYTES
    if limit and need > limit:
        raise BudgetExceededError(
            f"sample_parameters(n={n:.3g}) would need ≈ {format_bytes(need)} (≈ "
            f"{_SAMPLE_BYTES} bytes per sample), beyond half of this machine's memory "
            f"({format_bytes(limit)}); draw at most {limit // _SAMPLE_BYTES:,} at once, or "
            "stream the study in chunks (flexjoint.studies.runner.run_chunked)")


def sample_parameters(n: int, *, nominal: JointParams | None = None, spread: float = 0.2,
                      e1_0_range=(0.0, _DEG15), rng=None):
    """Draw ``n`` perturbed plants and initial errors (uniform, independent).

    Each of K, J_l, J_m, Mgl is ``nominal × U(1 − spread, 1 + spread)``; ``e1(0)`` is
    ``U(e1_0_range)`` [rad]. Draw order (fixed, part of the reproducibility contract): one
    ``(n, 4)`` uniform block for (K, J_m, J_l, Mgl) through :func:`draw`, then ``n``
    values of ``e1(0)``.

    Parameters
    ----------
    n : int
        Number of runs (>= 1).
    nominal : JointParams, optional
        Nominal plant (default :meth:`JointParams.paper`).
    spread : float
        Relative half-width in [0, 1) (default 0.2 = ±20 %).
    e1_0_range : (float, float)
        Range of the initial tracking error [rad] (default 0 to 15° in rad); LO <= HI.
    rng : numpy.random.Generator, int or None
        Source of randomness; an int seed (or a fresh one for None) is recorded in the
        result.

    Returns
    -------
    ParameterSample
        ``params`` (n JointParams), ``e1_0`` [rad], the nominal plant, spread and seed.

    Raises
    ------
    InvalidParameterError
        ``n`` < 1, ``spread`` outside [0, 1), or ``e1_0_range`` with LO > HI.

    Examples
    --------
    >>> import flexjoint as fj
    >>> s = fj.sample_parameters(3, rng=1)
    >>> len(s.params), s.seed, round(s.params[0].K, 3)     # K within ±20 % of 120 N·m/rad
    (3, 1, 120.567)
    """
    from flexjoint.models.disturbance import _coerce_rng

    n = check_int("n", n, minimum=1)
    _check_sample_memory(n)
    nominal = JointParams.paper() if nominal is None else nominal
    if not isinstance(nominal, JointParams):
        raise InvalidParameterError(
            f"nominal must be a JointParams, got {type(nominal).__name__}"
        )
    spread = check_in_range("spread", spread, 0.0, 1.0, lo_open=False,
                            hint="pass a relative half-width such as 0.2 for ±20 %")
    try:
        lo, hi = e1_0_range
    except (TypeError, ValueError):
        raise InvalidParameterError(
            f"e1_0_range must be a pair (LO, HI) in rad, got {e1_0_range!r}"
        ) from None
    lo = check_real("e1_0_range[0] (LO)", lo)
    hi = check_real("e1_0_range[1] (HI)", hi)
    if lo != hi:
        lo, hi = check_bounds("e1_0_range", (lo, hi), unit="rad")
    gen, seed = _coerce_rng(rng)
    factor = Uniform(1.0 - spread, 1.0 + spread)
    f = draw({name: factor for name in PARAMETER_NAMES}, gen, n)
    e1 = gen.uniform(lo, hi, size=n) if hi > lo else np.full(n, lo)
    vals = {name: f[name] * getattr(nominal, name) for name in PARAMETER_NAMES}
    params = tuple(JointParams(K=float(vals["K"][i]), J_m=float(vals["J_m"][i]),
                               J_l=float(vals["J_l"][i]), Mgl=float(vals["Mgl"][i]))
                   for i in range(n))
    e1.setflags(write=False)
    return ParameterSample(params=params, e1_0=e1, nominal=nominal, spread=spread,
                           e1_0_range_rad=(lo, hi), seed=seed)
