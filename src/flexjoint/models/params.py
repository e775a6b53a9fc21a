"""Physical parameters of the single-link flexible-joint manipulator (Table 1, section 4.1)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

from flexjoint.errors import check_positive, check_real, reject_unknown, suggest_keywords

__all__ = ["JointParams"]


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
