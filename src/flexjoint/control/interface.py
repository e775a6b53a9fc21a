"""The measurement and actuation chain of a digital controller (issue 27, item 1).

A :class:`DigitalInterface` is a property of the controller, like its ``sample_time``: what
the drive measures and how its torque reaches the motor. Set it with
:meth:`flexjoint.control.base.Controller.with_interface`; ``simulate()`` then runs the
``"digital"`` backend (:mod:`flexjoint.simulation.backends.digital`), the only one that
models it. The default (:meth:`DigitalInterface.ideal`) is the ideal chain of every other
sampled backend: exact angles and rates at the sample, torque applied at once, unlimited.

Per sample ``t_k = k T`` (``T = sample_time``), in this order:

1. **Measure.** ``θ̃_k = Q_m(θ(t_k) + ν_θ,k)``, ``q̃_k = Q_l(q(t_k) + ν_q,k)``: Gaussian noise
   ``ν ~ N(0, noise_std²)`` drawn from ``numpy.random.default_rng(noise_seed)`` (one
   ``(samples, 2)`` draw per run, recorded), then the encoder: ``Q(x) = Δ·⌊x/Δ + ½⌋`` with
   ``Δ = 2π / counts`` (the nearest count; error <= Δ/2), ``counts = None``: no quantisation.
2. **Rate.** ``velocity="exact"``: the motor rate θ̇(t_k) itself (a tachometer);
   ``"difference"``: the backward difference of the quantised angle
   ``(θ̃_k − θ̃_{k−1})/T`` (``θ̃_{−1} = θ̃_0``: the drive starts at rest).
3. **Sensing.** ``"full"``: the law uses ``(q̃, θ̃, rate)``; ``"motor+observer"``: only
   ``θ̃`` is used, through the observer (:mod:`flexjoint.control.observer`), whose estimate
   ``(q̂, θ̂, θ̂̇)`` goes into the law.
4. **Actuate.** The torque computed at sample ``k`` is applied from ``t_{k+d}``
   (``delay_samples = d``; 0 before the first one arrives), limited in rate to
   ``|τ_k − τ_{k−1}| <= torque_rate_limit·T`` and saturated to ``|τ| <= torque_limit``,
   then held (zero-order hold) until the next sample. The observer knows these (it predicts
   with the torque actually applied).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from flexjoint.errors import InvalidParameterError, InvalidTypeError, suggest_keywords

__all__ = ["DigitalInterface", "InterfaceError", "SENSING", "VELOCITY", "counts_of_bits"]

#: the sensing modes
SENSING = ("full", "motor+observer")
#: how the motor rate is obtained
VELOCITY = ("exact", "difference")


class InterfaceError(InvalidParameterError):
    """A measurement or actuation setting out of range (a ValueError)."""


def counts_of_bits(bits) -> int:
    """Counts per revolution of a ``bits``-bit encoder (``2**bits``)."""
    if isinstance(bits, bool) or not isinstance(bits, (int, np.integer)) or not 1 <= bits <= 40:
        raise InterfaceError(
            f"encoder bits must be an integer in [1, 40], got {bits!r}; e.g. 17 for a "
            "17-bit encoder (131072 counts per revolution)")
    return int(2 ** int(bits))


def _counts(name: str, value) -> tuple[int, ...] | None:
    if value is None:
        return None
    vals = value if isinstance(value, (tuple, list)) else (value,)
    out = []
    for v in vals:
        if isinstance(v, bool) or not isinstance(v, (int, np.integer, float)):
            raise InterfaceError(
                f"DigitalInterface.{name} must be a positive integer number of counts per "
                f"revolution (or None: no quantisation), got {v!r}")
        if isinstance(v, float) and not v.is_integer():
            raise InterfaceError(
                f"DigitalInterface.{name} must be an integer number of counts per revolution, "
                f"got {v!r}; e.g. 2**17 = 131072 for a 17-bit encoder")
        if v <= 0:
            raise InterfaceError(
                f"DigitalInterface.{name} must be > 0 counts per revolution, got {v!r}; "
                "pass e.g. 2**17 (17 bit) or None (no quantisation)")
        out.append(int(v))
    if not out:
        raise InterfaceError(f"DigitalInterface.{name} must not be empty")
    return tuple(out)


def _limit(name: str, value, unit: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InterfaceError(f"DigitalInterface.{name} must be a number of {unit} or None, "
                             f"got {value!r}")
    v = float(value)
    if not v > 0.0 or math.isnan(v):
        raise InterfaceError(f"DigitalInterface.{name} must be > 0 {unit} (None: no limit), "
                             f"got {value!r}")
    return None if math.isinf(v) else v


@suggest_keywords
@dataclass(frozen=True)
class DigitalInterface:
    """The measurement and actuation chain of a digital controller (module docstring).

    Parameters
    ----------
    delay_samples : int
        Computation delay d >= 0 [samples]: the torque of sample k acts from sample k + d.
    motor_counts, link_counts : int, tuple of int, or None
        Encoder counts per revolution of the motor and link angle (per joint; one value for
        every joint); None: no quantisation.
    velocity : {"exact", "difference"}
        The motor rate: exact, or the backward difference of the quantised angle.
    noise_std : float
        Standard deviation of the measurement noise on each angle [rad] (0: none).
    noise_seed : int
        Seed of ``numpy.random.default_rng`` for that noise (recorded).
    torque_limit : float or None
        Saturation |τ| <= torque_limit [N·m].
    torque_rate_limit : float or None
        |dτ/dt| <= torque_rate_limit [N·m/s] (per sample: ``limit·T``).
    sensing : {"full", "motor+observer"}
        What the law sees (module docstring).
    observer : LuenbergerObserver or NonlinearObserver, optional
        The observer of ``sensing="motor+observer"`` (default: a
        :class:`~flexjoint.control.observer.NonlinearObserver` with its default poles).
    """

    delay_samples: int = 0
    motor_counts: Any = None
    link_counts: Any = None
    velocity: str = "exact"
    noise_std: float = 0.0
    noise_seed: int = 0
    torque_limit: float | None = None
    torque_rate_limit: float | None = None
    sensing: str = "full"
    observer: Any = field(default=None)

    def __post_init__(self) -> None:
        d = self.delay_samples
        if isinstance(d, bool) or not isinstance(d, (int, np.integer, float)) or (
                isinstance(d, float) and not d.is_integer()):
            raise InterfaceError(
                f"DigitalInterface.delay_samples must be a non-negative integer number of "
                f"samples, got {d!r}; e.g. 1 (the torque of sample k acts from sample k+1)")
        if d < 0:
            raise InterfaceError(
                f"DigitalInterface.delay_samples must be >= 0 samples, got {d!r}; a torque "
                "cannot act before it is computed")
        object.__setattr__(self, "delay_samples", int(d))
        object.__setattr__(self, "motor_counts", _counts("motor_counts", self.motor_counts))
        object.__setattr__(self, "link_counts", _counts("link_counts", self.link_counts))
        if self.velocity not in VELOCITY:
            raise InterfaceError(f"DigitalInterface.velocity must be one of "
                                 f"{', '.join(map(repr, VELOCITY))}, got {self.velocity!r}")
        if self.sensing not in SENSING:
            raise InterfaceError(f"DigitalInterface.sensing must be one of "
                                 f"{', '.join(map(repr, SENSING))}, got {self.sensing!r}")
        ns = self.noise_std
        if isinstance(ns, bool) or not isinstance(ns, (int, float, np.integer, np.floating)) \
                or not (math.isfinite(float(ns)) and float(ns) >= 0.0):
            raise InterfaceError(
                f"DigitalInterface.noise_std must be a finite number >= 0 rad, got {ns!r}")
        object.__setattr__(self, "noise_std", float(ns))
        seed = self.noise_seed
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise InterfaceError(
                f"DigitalInterface.noise_seed must be an integer >= 0, got {seed!r}")
        object.__setattr__(self, "noise_seed", int(seed))
        object.__setattr__(self, "torque_limit", _limit("torque_limit", self.torque_limit,
                                                        "N·m"))
        object.__setattr__(self, "torque_rate_limit",
                           _limit("torque_rate_limit", self.torque_rate_limit, "N·m/s"))
        if self.observer is not None:
            from flexjoint.control.observer import ObserverSpec

            if not isinstance(self.observer, ObserverSpec):
                raise InvalidTypeError(
                    f"DigitalInterface.observer must be a LuenbergerObserver or "
                    f"NonlinearObserver, got {type(self.observer).__name__}")
        if self.sensing == "motor+observer" and self.observer is None:
            from flexjoint.control.observer import NonlinearObserver

            object.__setattr__(self, "observer", NonlinearObserver())

    @classmethod
    def ideal(cls) -> DigitalInterface:
        """Exact measurements, no delay, no limits: what the other sampled backends model."""
        return cls()

    @classmethod
    def encoders(cls, motor_bits: int | None, link_bits: int | None = None, **kw
                 ) -> DigitalInterface:
        """Quantised encoders of ``motor_bits`` / ``link_bits`` (None: exact; default: the
        motor's) with the rate by backward difference; ``kw`` the other fields."""
        link_bits = motor_bits if link_bits is None else link_bits
        kw.setdefault("velocity", "difference")
        return cls(motor_counts=None if motor_bits is None else counts_of_bits(motor_bits),
                   link_counts=None if link_bits is None else counts_of_bits(link_bits), **kw)

    @property
    def is_ideal(self) -> bool:
        """True when the chain is the ideal one (the other sampled backends run it)."""
        return (self.delay_samples == 0 and self.motor_counts is None
                and self.link_counts is None and self.velocity == "exact"
                and self.noise_std == 0.0 and self.torque_limit is None
                and self.torque_rate_limit is None and self.sensing == "full")

    def quantum(self, which: str, joint: int = 0) -> float:
        """The encoder resolution Δ = 2π/counts [rad] of ``"motor"`` or ``"link"`` (0: none)."""
        c = self.motor_counts if which == "motor" else self.link_counts
        if c is None:
            return 0.0
        return 2.0 * math.pi / c[joint if len(c) > 1 else 0]

    def describe(self) -> str:
        """One line: the chain in words."""
        parts = [f"delay {self.delay_samples} sample(s)"]
        for which in ("motor", "link"):
            c = self.motor_counts if which == "motor" else self.link_counts
            if c is None:
                parts.append(f"{which} angle exact")
            else:
                bits = [math.log2(v) for v in c]
                parts.append(f"{which} encoder " + "/".join(
                    f"{b:.0f} bit" if b.is_integer() else f"{2 ** b:.0f} counts" for b in bits))
        parts.append("rate " + ("exact" if self.velocity == "exact" else
                                "by backward difference of the quantised angle"))
        if self.noise_std:
            parts.append(f"noise {self.noise_std:g} rad (seed {self.noise_seed})")
        if self.torque_limit is not None:
            parts.append(f"|τ| <= {self.torque_limit:g} N·m")
        if self.torque_rate_limit is not None:
            parts.append(f"|dτ/dt| <= {self.torque_rate_limit:g} N·m/s")
        parts.append("sensing " + self.sensing + (
            f" ({self.observer.describe()})" if self.observer is not None else ""))
        return ", ".join(parts)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["observer"] = None if self.observer is None else self.observer.to_dict()
        for k in ("motor_counts", "link_counts"):
            if d[k] is not None:
                d[k] = list(d[k])
        return d
