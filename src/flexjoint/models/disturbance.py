"""Parametric motor-side disturbance torque ``d(t)`` (enters eq. 2 as ``d/J_m``).

``d(t) = A_step · H(t - t_step) + Σ_k a_k sin(w_k t + φ_k)`` [N·m], with ``H`` the unit step
(``H(0) = 1``). All parameters are plain floats / 1-D float arrays so compiled kernels can
take them as arguments (:meth:`Disturbance.arrays`). The controller never sees ``d``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from flexjoint.errors import (
    InvalidParameterError,
    check_array,
    check_int,
    check_positive,
    check_real,
    reject_unknown,
    suggest_keywords,
)

__all__ = ["Disturbance", "DisturbanceBatch"]


def _as_1d(name: str, value: Any) -> np.ndarray:
    arr = check_array(name, value)
    if arr.ndim > 1:
        raise InvalidParameterError(f"{name} must be a 1-D sequence, got shape {arr.shape}")
    arr = np.atleast_1d(arr).astype(float)
    arr.setflags(write=False)
    return arr


def _coerce_rng(rng):
    if isinstance(rng, np.random.Generator):
        return rng, None
    if rng is None or (isinstance(rng, (int, np.integer)) and not isinstance(rng, bool)):
        seed = None if rng is None else int(rng)
        if seed is not None and seed < 0:
            raise InvalidParameterError(
                f"rng seed must be >= 0, got {seed}; pass a non-negative int, a "
                "numpy.random.Generator or None")
        if seed is None:
            seed = int(np.random.SeedSequence().entropy % (2**63))
        return np.random.default_rng(seed), seed
    raise InvalidParameterError(
        f"rng must be a numpy.random.Generator, an int seed or None, got {type(rng).__name__}"
    )


@suggest_keywords
@dataclass(frozen=True, eq=False)
class Disturbance:
    """Step plus sum of sinusoids on the motor side [N·m].

    Parameters
    ----------
    step_amplitude : float
        Step height [N·m] (0 = no step).
    step_time : float
        Step onset [s].
    sin_amplitudes, sin_frequencies, sin_phases : sequence of float
        Amplitudes a_k [N·m], angular frequencies w_k [rad/s] (>= 0), phases φ_k [rad];
        equal lengths (phases default to zeros when omitted).
    seed : int or None
        Seed that produced random phases (recorded only; set by :meth:`band_limited`).

    Raises
    ------
    InvalidParameterError
        Non-finite values, negative frequencies or sequences of unequal lengths.

    Examples
    --------
    >>> import flexjoint as fj
    >>> d = fj.Disturbance.step(2.0, 3.5)          # 2 N·m from t = 3.5 s
    >>> d.step_amplitude, d.step_time, d.is_zero
    (2.0, 3.5, False)
    """

    step_amplitude: float = 0.0
    step_time: float = 0.0
    sin_amplitudes: Any = ()
    sin_frequencies: Any = ()
    sin_phases: Any = ()
    seed: int | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "step_amplitude", check_real("step_amplitude", self.step_amplitude))
        set_(self, "step_time", check_real("step_time", self.step_time))
        a = _as_1d("sin_amplitudes", self.sin_amplitudes)
        w = _as_1d("sin_frequencies", self.sin_frequencies)
        p = _as_1d("sin_phases", self.sin_phases)
        if p.size == 0 and a.size:
            p = np.zeros_like(a)
            p.setflags(write=False)
        if not a.size == w.size == p.size:
            raise InvalidParameterError(
                "sin_amplitudes, sin_frequencies and sin_phases must have equal lengths, got "
                f"{a.size}, {w.size}, {p.size}; pass one amplitude, frequency and phase per "
                "sinusoid"
            )
        if np.any(w < 0):
            raise InvalidParameterError(
                f"sin_frequencies must be >= 0 rad/s, got {w.min()!r}; use a phase shift for "
                "sign changes"
            )
        set_(self, "sin_amplitudes", a)
        set_(self, "sin_frequencies", w)
        set_(self, "sin_phases", p)

    # -- constructors ---------------------------------------------------------------------------
    @classmethod
    def none(cls) -> Disturbance:
        """No disturbance (d ≡ 0).

        Returns
        -------
        Disturbance

        Examples
        --------
        >>> import flexjoint as fj
        >>> fj.Disturbance.none() == fj.Disturbance()
        True
        """
        return cls()

    @classmethod
    def step(cls, amplitude: float, time: float = 0.0) -> Disturbance:
        """A step of ``amplitude`` N·m at ``time`` s.

        Parameters
        ----------
        amplitude : float
            Step height [N·m].
        time : float
            Onset [s].

        Returns
        -------
        Disturbance
            ``d(t) = amplitude`` for ``t >= time``, 0 before.

        Examples
        --------
        >>> import flexjoint as fj
        >>> d = fj.Disturbance.step(2.0, 1.0)              # 2 N·m from t = 1 s
        >>> d.step_amplitude, d.step_time
        (2.0, 1.0)
        """
        return cls(step_amplitude=amplitude, step_time=time)

    @classmethod
    def band_limited(cls, rms: float, f_lo: float, f_hi: float, n: int = 32,
                     rng=None) -> Disturbance:
        """Band-limited noise: ``n`` equal-amplitude sinusoids, frequencies evenly spaced in
        ``[f_lo, f_hi]`` Hz, seeded random phases; RMS value ``rms`` N·m (time average).

        ``rng`` is a Generator, an int seed or None (a fresh seed, recorded in ``seed``).

        Parameters
        ----------
        rms : float
            RMS value [N·m], > 0.
        f_lo, f_hi : float
            Band [Hz], 0 <= f_lo <= f_hi.
        n : int
            Number of sinusoids (>= 1).
        rng : numpy.random.Generator, int or None
            Source of the random phases.

        Returns
        -------
        Disturbance
            ``n`` sinusoids of amplitude ``rms·√(2/n)``; ``seed`` records an int seed.

        Raises
        ------
        InvalidParameterError
            An RMS <= 0, a band with LO > HI or ``n`` < 1.

        Examples
        --------
        >>> import flexjoint as fj
        >>> d = fj.Disturbance.band_limited(0.2, 1.0, 20.0, n=8, rng=3)
        >>> d.seed, len(d.sin_amplitudes)
        (3, 8)
        """
        rms = check_positive("rms", rms, unit="N·m")
        f_lo = check_positive("f_lo", f_lo, unit="Hz")
        f_hi = check_positive("f_hi", f_hi, unit="Hz")
        if not f_hi >= f_lo:
            raise InvalidParameterError(
                f"f_hi must be >= f_lo, got f_lo={f_lo!r} Hz, f_hi={f_hi!r} Hz; swap them"
            )
        n = check_int("n", n, minimum=1)
        gen, seed = _coerce_rng(rng)
        freqs = 2.0 * math.pi * np.linspace(f_lo, f_hi, n)
        phases = gen.uniform(0.0, 2.0 * math.pi, n)
        amp = rms * math.sqrt(2.0 / n) * np.ones(n)
        return cls(sin_amplitudes=amp, sin_frequencies=freqs, sin_phases=phases, seed=seed)

    # -- evaluation -----------------------------------------------------------------------------
    @property
    def is_zero(self) -> bool:
        return self.step_amplitude == 0.0 and not np.any(self.sin_amplitudes)

    def __call__(self, t) -> np.ndarray:
        """``d(t)`` [N·m], same shape as ``t``."""
        t = np.asarray(t, dtype=float)
        out = np.where(t >= self.step_time, self.step_amplitude, 0.0)
        if self.sin_amplitudes.size:
            arg = t[..., None] * self.sin_frequencies + self.sin_phases
            out = out + np.sin(arg) @ self.sin_amplitudes
        return out

    def arrays(self) -> tuple[float, float, np.ndarray, np.ndarray, np.ndarray]:
        """``(step_amplitude, step_time, amplitudes, frequencies, phases)`` for kernels.

        Returns
        -------
        tuple
            ``step_amplitude`` [N·m], ``step_time`` [s] and copies of the sinusoid
            amplitudes [N·m], frequencies [rad/s] and phases [rad].

        Examples
        --------
        >>> import flexjoint as fj
        >>> amp, t0, a, w, ph = fj.Disturbance.step(2.0, 1.0).arrays()
        >>> amp, t0, a.size
        (2.0, 1.0, 0)
        """
        return (self.step_amplitude, self.step_time, np.array(self.sin_amplitudes),
                np.array(self.sin_frequencies), np.array(self.sin_phases))

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (JSON friendly; keys carry their units).

        Returns
        -------
        dict
            ``step_amplitude_Nm``, ``step_time_s``, ``sin_amplitudes_Nm``,
            ``sin_frequencies_rad_per_s``, ``sin_phases_rad`` and ``seed``;
            :meth:`from_dict` reads it back.

        Examples
        --------
        >>> import flexjoint as fj
        >>> d = fj.Disturbance.step(2.0, 1.0).to_dict()
        >>> d["step_amplitude_Nm"], d["step_time_s"]                     # [N·m], [s]
        (2.0, 1.0)
        >>> fj.Disturbance.from_dict(d) == fj.Disturbance.step(2.0, 1.0)
        True
        """
        return {
            "step_amplitude_Nm": self.step_amplitude,
            "step_time_s": self.step_time,
            "sin_amplitudes_Nm": self.sin_amplitudes.tolist(),
            "sin_frequencies_rad_per_s": self.sin_frequencies.tolist(),
            "sin_phases_rad": self.sin_phases.tolist(),
            "seed": self.seed,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Disturbance:
        """The inverse of :meth:`to_dict` (unknown keys rejected by name).

        Parameters
        ----------
        data : dict
            Keys of :meth:`to_dict` (``step_amplitude_Nm``, ``step_time_s``,
            ``sin_amplitudes_Nm``, ``sin_frequencies_rad_per_s``, ``sin_phases_rad``,
            ``seed``); missing ones take their defaults.

        Returns
        -------
        Disturbance

        Raises
        ------
        UnknownOptionError
            An unknown key (the message suggests the closest one).

        Examples
        --------
        >>> import flexjoint as fj
        >>> fj.Disturbance.from_dict({"step_amplitude_Nm": 2.0, "step_time_s": 1.0}).step_time
        1.0
        """
        keys = {"step_amplitude_Nm": "step_amplitude", "step_time_s": "step_time",
                "sin_amplitudes_Nm": "sin_amplitudes",
                "sin_frequencies_rad_per_s": "sin_frequencies",
                "sin_phases_rad": "sin_phases", "seed": "seed"}
        reject_unknown(data, keys, context="[disturbance]")
        return cls(**{keys[k]: v for k, v in data.items()})

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Disturbance):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        return hash(repr(self.to_dict()))


class DisturbanceBatch(Sequence):
    """``B`` disturbances as columns: the batch form of :class:`Disturbance`.

    A sequence of :class:`Disturbance` (``batch[i]`` builds run ``i``'s object on demand)
    held as read-only arrays: ``step_amplitude``, ``step_time`` ``(B,)`` and
    ``sin_amplitudes``, ``sin_frequencies``, ``sin_phases`` ``(B, S)`` (S sinusoids per run).
    :func:`flexjoint.simulate` takes it as the ``disturbance=`` of a batch and packs the
    columns without per-run objects.

    Parameters
    ----------
    step_amplitude, step_time : float or array_like (B,)
    sin_amplitudes, sin_frequencies, sin_phases : array_like (S,) or (B, S)
        Shared rows broadcast over the batch (phases default to zeros).
    size : int, optional
        ``B`` when no argument has a batch axis.
    """

    def __init__(self, step_amplitude=0.0, step_time=0.0, sin_amplitudes=(),
                 sin_frequencies=(), sin_phases=None, *, size: int | None = None):
        sa = check_array("step_amplitude", step_amplitude)
        st = check_array("step_time", step_time)
        a = check_array("sin_amplitudes", sin_amplitudes)
        w = check_array("sin_frequencies", sin_frequencies)
        p = np.zeros(w.shape) if sin_phases is None else check_array("sin_phases",
                                                                     sin_phases)
        for name, v, top in (("step_amplitude", sa, 1), ("step_time", st, 1),
                             ("sin_amplitudes", a, 2), ("sin_frequencies", w, 2),
                             ("sin_phases", p, 2)):
            if v.ndim > top:
                form = "(B,)" if top == 1 else "(S,) or (B, S)"
                raise InvalidParameterError(
                    f"{name} must have at most {top} dimension(s) {form}, got shape {v.shape}")
        sizes = {v.shape[0] for v in (sa, st) if v.ndim == 1}
        sizes |= {v.shape[0] for v in (a, w, p) if v.ndim == 2}
        if size is not None:
            sizes.add(int(size))
        if len(sizes) != 1 or 0 in sizes:
            raise InvalidParameterError(
                "DisturbanceBatch: the batch axes must have one common length B >= 1 (give "
                f"size=B when nothing is batched), got lengths {sorted(sizes)}")
        b = sizes.pop()
        n_sin = {v.shape[-1] for v in (a, w, p) if v.ndim >= 1}
        if len(n_sin) > 1:
            raise InvalidParameterError(
                "sin_amplitudes, sin_frequencies and sin_phases must have equal lengths, got "
                f"{sorted(n_sin)}; pass one amplitude, frequency and phase per sinusoid")
        m = n_sin.pop() if n_sin else 0
        if np.any(w < 0):
            raise InvalidParameterError(
                f"sin_frequencies must be >= 0 rad/s, got {w.min()!r}; use a phase shift for "
                "sign changes")

        def col(v, shape):
            out = np.array(np.broadcast_to(v, shape), dtype=float)
            out.flags.writeable = False
            return out

        self.step_amplitude = col(sa, (b,))
        self.step_time = col(st, (b,))
        self.sin_amplitudes = col(a, (b, m))
        self.sin_frequencies = col(w, (b, m))
        self.sin_phases = col(p, (b, m))
        self._items: list | None = None

    @classmethod
    def from_disturbances(cls, dists: Sequence[Disturbance]) -> DisturbanceBatch:
        """The columns of a non-empty sequence of :class:`Disturbance` of equal sinusoid count."""
        ds = tuple(dists)
        if not ds or not all(isinstance(d, Disturbance) for d in ds):
            raise InvalidParameterError(
                "DisturbanceBatch.from_disturbances takes a non-empty sequence of Disturbance")
        return cls([d.step_amplitude for d in ds], [d.step_time for d in ds],
                   np.array([d.sin_amplitudes for d in ds]).reshape(len(ds), -1),
                   np.array([d.sin_frequencies for d in ds]).reshape(len(ds), -1),
                   np.array([d.sin_phases for d in ds]).reshape(len(ds), -1))

    def __len__(self) -> int:
        return int(self.step_amplitude.shape[0])

    def _item(self, i: int) -> Disturbance:
        return Disturbance(step_amplitude=float(self.step_amplitude[i]),
                           step_time=float(self.step_time[i]),
                           sin_amplitudes=self.sin_amplitudes[i],
                           sin_frequencies=self.sin_frequencies[i],
                           sin_phases=self.sin_phases[i])

    def __getitem__(self, i):
        if isinstance(i, slice) or (isinstance(i, np.ndarray) and i.ndim == 1):
            return DisturbanceBatch(self.step_amplitude[i], self.step_time[i],
                                    self.sin_amplitudes[i], self.sin_frequencies[i],
                                    self.sin_phases[i])
        i = int(i)
        b = len(self)
        if not -b <= i < b:
            raise IndexError(f"run {i} out of range for a batch of {b} disturbances")
        return self._items[i] if self._items is not None else self._item(i)

    def __iter__(self):
        if self._items is None:
            self._items = [self._item(i) for i in range(len(self))]
        return iter(self._items)

    @property
    def is_zero(self) -> bool:
        return not np.any(self.step_amplitude) and not np.any(self.sin_amplitudes)

    def to_dict(self) -> dict[str, Any]:
        return {"step_amplitude_Nm": self.step_amplitude.tolist(),
                "step_time_s": self.step_time.tolist(),
                "sin_amplitudes_Nm": self.sin_amplitudes.tolist(),
                "sin_frequencies_rad_per_s": self.sin_frequencies.tolist(),
                "sin_phases_rad": self.sin_phases.tolist()}

    def __repr__(self) -> str:
        return (f"DisturbanceBatch(B={len(self)}, sinusoids={self.sin_amplitudes.shape[1]})")
