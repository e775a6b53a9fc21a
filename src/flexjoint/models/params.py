"""Physical parameters of the single-link flexible-joint manipulator (Table 1, section 4.1)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import numpy as np

from flexjoint.errors import (
    InvalidParameterError,
    check_array,
    check_positive,
    check_real,
    reject_unknown,
    suggest_keywords,
)

__all__ = ["JointParams", "JointParamsBatch"]


@suggest_keywords
@dataclass(frozen=True)
class JointParams:
    """Single-link flexible-joint parameters (SI units).

    Parameters
    ----------
    K : float
        Joint stiffness [N·m/rad], > 0.
    J_m : float
        Motor rotor inertia [kg·m²], > 0.
    J_l : float
        Link inertia [kg·m²], > 0.
    Mgl : float
        Gravity torque amplitude M·g·l [N·m], >= 0 (0 removes gravity).

    Raises
    ------
    InvalidParameterError
        ``K``, ``J_m`` or ``J_l`` not > 0, ``Mgl < 0``, a non-finite value, or ratios
        (``K/J_l``, ``Mgl/K``, ...) outside the double range; an unknown keyword is refused
        with the closest valid name.

    Notes
    -----
    Model of eq. 2: ``J_l η̈ + K(η − ϑ) + Mgl sin η = 0``, ``J_m ϑ̈ + K(ϑ − η) = τ_m``
    (η the link, ϑ the motor angle [rad], τ_m the motor torque [N·m]). Methods:
    :meth:`paper` (section 4.1's values), :meth:`replace`, :meth:`to_dict` /
    :meth:`from_dict`; property :attr:`omega` (the natural frequency √(K/J_l) [rad/s]).

    Examples
    --------
    >>> import flexjoint as fj
    >>> p = fj.JointParams.paper()
    >>> p
    JointParams(K=120.0, J_m=10.0, J_l=8.0, Mgl=10.0)
    >>> round(p.omega, 4)                     # rad/s
    3.873
    >>> p.replace(K=100.0).K                  # N·m/rad
    100.0
    """

    K: float
    J_m: float
    J_l: float
    Mgl: float

    def __post_init__(self) -> None:
        for name, unit in (("K", "N·m/rad"), ("J_m", "kg·m²"), ("J_l", "kg·m²")):
            object.__setattr__(
                self, name, check_positive(f"JointParams.{name}", getattr(self, name), unit=unit)
            )
        mgl = check_real("JointParams.Mgl", self.Mgl)
        if mgl < 0.0:
            from flexjoint.errors import InvalidParameterError

            raise InvalidParameterError(
                f"JointParams.Mgl must be >= 0 N·m, got {mgl!r} N·m; pass the gravity torque "
                "M·g·l as a non-negative number (0 disables gravity)"
            )
        object.__setattr__(self, "Mgl", mgl)
        # derived quantities of eqs. 2/17 must stay in the double range (no silent inf/0)
        for label, value, low in (("K/J_l (ω² of eq. 17)", self.K / self.J_l, 1e-150),
                                  ("K/J_m", self.K / self.J_m, 1e-150),
                                  ("Mgl/K", mgl / self.K, 0.0), ("Mgl/J_l", mgl / self.J_l, 0.0)):
            if not math.isfinite(value) or not (low < value < 1e150 or value == low == 0.0):
                from flexjoint.errors import InvalidParameterError

                raise InvalidParameterError(
                    f"JointParams: {label} = {value!r} from K={self.K!r}, J_m={self.J_m!r}, "
                    f"J_l={self.J_l!r}, Mgl={mgl!r} leaves the meaningful double range "
                    "(1e-150 for K/J, up to 1e150); choose physically consistent parameters")

    @classmethod
    def paper(cls) -> JointParams:
        """The parameters of section 4.1: K = 120 N·m/rad, J_m = 10, J_l = 8 kg·m², Mgl = 10 N·m.

        Returns
        -------
        JointParams
            The paper's joint.

        Examples
        --------
        >>> import flexjoint as fj
        >>> p = fj.JointParams.paper()
        >>> p.K, p.J_m, p.J_l, p.Mgl, round(p.omega, 4)      # ω = √(K/J_l) [rad/s]
        (120.0, 10.0, 8.0, 10.0, 3.873)
        """
        return cls(K=120.0, J_m=10.0, J_l=8.0, Mgl=10.0)

    @property
    def omega(self) -> float:
        """Joint natural frequency ω = √(K/J_l) [rad/s] (eq. 17)."""
        return math.sqrt(self.K / self.J_l)

    def to_dict(self) -> dict[str, float]:
        """``{"K": ..., "J_m": ..., "J_l": ..., "Mgl": ...}`` (SI units, as the fields).

        Returns
        -------
        dict of str -> float
            The four fields; :meth:`from_dict` reads it back.

        Examples
        --------
        >>> import flexjoint as fj
        >>> fj.JointParams.paper().to_dict()
        {'K': 120.0, 'J_m': 10.0, 'J_l': 8.0, 'Mgl': 10.0}
        >>> fj.JointParams.from_dict(fj.JointParams.paper().to_dict()) == fj.JointParams.paper()
        True
        """
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> JointParams:
        """Build from ``{"K": ..., "J_m": ..., "J_l": ..., "Mgl": ...}`` (all four keys).

        Parameters
        ----------
        data : mapping
            K [N·m/rad], J_m and J_l [kg·m²], Mgl [N·m].

        Returns
        -------
        JointParams
            Validated as the constructor.

        Raises
        ------
        InvalidTypeError
            ``data`` is not a mapping.
        InvalidParameterError
            A missing or unknown key, or a value out of range.

        Examples
        --------
        >>> import flexjoint as fj
        >>> p = fj.JointParams.paper()
        >>> fj.JointParams.from_dict(p.to_dict()) == p
        True
        """
        from collections.abc import Mapping

        from flexjoint.errors import InvalidParameterError, InvalidTypeError

        if not isinstance(data, Mapping):
            raise InvalidTypeError(
                f"JointParams.from_dict needs a mapping with keys K, J_m, J_l, Mgl, got "
                f"{type(data).__name__}; pass e.g. JointParams.paper().to_dict()")
        reject_unknown(data, [f.name for f in fields(cls)], context="[plant]")
        missing = [f.name for f in fields(cls) if f.name not in data]
        if missing:
            raise InvalidParameterError(
                f"JointParams.from_dict: missing key(s) {', '.join(missing)}; give all of K, "
                "J_m, J_l, Mgl")
        return cls(**data)

    def replace(self, **changes: float) -> JointParams:
        """A copy with some fields changed (validated as the constructor).

        Parameters
        ----------
        **changes : float
            New values of ``K`` [N·m/rad], ``J_m``, ``J_l`` [kg·m²] or ``Mgl`` [N·m].

        Returns
        -------
        JointParams
            The copy (this one is unchanged).

        Raises
        ------
        UnknownKeywordError
            An unknown field name (the message lists the allowed ones).
        InvalidParameterError
            A value out of range.

        Examples
        --------
        >>> import flexjoint as fj
        >>> fj.JointParams.paper().replace(K=100.0)
        JointParams(K=100.0, J_m=10.0, J_l=8.0, Mgl=10.0)
        """
        reject_unknown(changes, [f.name for f in fields(self)], context="JointParams.replace")
        return replace(self, **changes)


_FIELDS = ("K", "J_m", "J_l", "Mgl")


class JointParamsBatch(Sequence):
    """``B`` single-joint plants as columns: the batch form of :class:`JointParams`.

    A sequence of :class:`JointParams` (``batch[i]`` builds run ``i``'s object on demand)
    whose parameters are held as read-only ``(B,)`` float arrays ``K, J_m, J_l, Mgl``, validated
    at once (the limits of :class:`JointParams`). :func:`flexjoint.simulate` takes it as the
    ``plant`` of a batch and packs the columns without building per-run objects (what a
    Monte Carlo study of 10⁵ plants needs).

    Parameters
    ----------
    K, J_m, J_l, Mgl : float or array_like (B,)
        Columns (SI units, as :class:`JointParams`); scalars broadcast to the batch.
    size : int, optional
        ``B`` when every column is a scalar.

    Examples
    --------
    >>> import numpy as np
    >>> from flexjoint.models.params import JointParamsBatch
    >>> b = JointParamsBatch(K=np.array([100.0, 120.0]), J_m=10.0, J_l=8.0, Mgl=10.0)
    >>> len(b), b[1]
    (2, JointParams(K=120.0, J_m=10.0, J_l=8.0, Mgl=10.0))
    """

    def __init__(self, K, J_m, J_l, Mgl, *, size: int | None = None):
        cols = {name: check_array(f"JointParamsBatch.{name}", v)
                for name, v in zip(_FIELDS, (K, J_m, J_l, Mgl), strict=True)}
        for name, a in cols.items():
            if a.ndim > 1:
                raise InvalidParameterError(
                    f"JointParamsBatch.{name} must be a scalar or a 1-D array (B,), got shape "
                    f"{a.shape}")
        sizes = {a.size for a in cols.values() if a.ndim == 1}
        if size is not None:
            sizes.add(int(size))
        if len(sizes) > 1 or 0 in sizes or not sizes:
            raise InvalidParameterError(
                "JointParamsBatch columns must have one common length B >= 1 (scalars "
                f"broadcast; all scalars need size=B), got lengths {sorted(sizes)}")
        b = sizes.pop()
        for name, unit in (("K", "N·m/rad"), ("J_m", "kg·m²"), ("J_l", "kg·m²")):
            bad = np.flatnonzero(~(cols[name] > 0.0))
            if bad.size:
                v = np.broadcast_to(cols[name], (b,))[bad[0] if cols[name].ndim else 0]
                raise InvalidParameterError(
                    f"JointParamsBatch.{name} must be > 0 {unit}, got {v!r} {unit} (run "
                    f"{int(bad[0])}); pass positive values")
        bad = np.flatnonzero(cols["Mgl"] < 0.0)
        if bad.size:
            raise InvalidParameterError(
                f"JointParamsBatch.Mgl must be >= 0 N·m, got {cols['Mgl'].min()!r} N·m (run "
                f"{int(bad[0])}); pass the gravity torque M·g·l as non-negative numbers")
        k, jm, jl, mgl = (cols[n] for n in _FIELDS)
        with np.errstate(all="ignore"):
            for label, value, low in (("K/J_l", k / jl, 1e-150), ("K/J_m", k / jm, 1e-150),
                                      ("Mgl/K", mgl / k, 0.0), ("Mgl/J_l", mgl / jl, 0.0)):
                ok = np.isfinite(value) & (((low < value) & (value < 1e150))
                                           | ((value == 0.0) & (low == 0.0)))
                if not np.all(ok):
                    i = int(np.flatnonzero(~np.broadcast_to(ok, (b,)))[0])
                    raise InvalidParameterError(
                        f"JointParamsBatch: {label} of run {i} leaves the meaningful double "
                        "range (1e-150 for K/J, up to 1e150); choose physically consistent "
                        "parameters")
        for name in _FIELDS:
            a = np.array(np.broadcast_to(cols[name], (b,)))    # own copy, read-only
            a.flags.writeable = False
            setattr(self, name, a)
        self._items: list | None = None

    @classmethod
    def from_params(cls, params: Sequence[JointParams]) -> JointParamsBatch:
        """The columns of a non-empty sequence of :class:`JointParams`."""
        ps = tuple(params)
        if not ps or not all(isinstance(p, JointParams) for p in ps):
            raise InvalidParameterError(
                "JointParamsBatch.from_params takes a non-empty sequence of JointParams")
        return cls(*(np.array([getattr(p, n) for p in ps], dtype=float) for n in _FIELDS))

    #: a batch of plain plants has no motor friction (``models.friction``)
    friction = None

    def __len__(self) -> int:
        return int(self.K.shape[0])

    def __getitem__(self, i):
        if isinstance(i, slice) or (isinstance(i, np.ndarray) and i.ndim == 1):
            return JointParamsBatch(*(getattr(self, n)[i] for n in _FIELDS))
        i = int(i)
        b = len(self)
        if not -b <= i < b:
            raise IndexError(f"run {i} out of range for a batch of {b} plants")
        if self._items is not None:
            return self._items[i]
        return JointParams(*(float(getattr(self, n)[i]) for n in _FIELDS))

    def __iter__(self):
        if self._items is None:
            self._items = [JointParams(*map(float, row)) for row in
                           zip(*(getattr(self, n).tolist() for n in _FIELDS), strict=True)]
        return iter(self._items)

    def columns(self) -> dict[str, np.ndarray]:
        """``{"K": (B,), "J_m": ..., "J_l": ..., "Mgl": ...}`` (read-only views)."""
        return {n: getattr(self, n) for n in _FIELDS}

    def all_equal(self) -> bool:
        """Whether every run has the same plant."""
        return all(bool(np.all(getattr(self, n) == getattr(self, n)[0])) for n in _FIELDS)

    def to_dict(self) -> dict[str, list[float]]:
        return {n: getattr(self, n).tolist() for n in _FIELDS}

    def __repr__(self) -> str:
        return f"JointParamsBatch(B={len(self)}, K[0]={self.K[0]!r}, ...)"
