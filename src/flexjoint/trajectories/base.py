"""The Trajectory seam: a reference that evaluates position and derivatives at times ``t``."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from flexjoint.errors import check_array, check_int

__all__ = ["Trajectory"]


class Trajectory(ABC):
    """A rest-to-rest reference ``r(t)`` defined on ``[0, t_f]``, held constant outside.

    Subclasses implement :meth:`_evaluate_impl` on ``0 <= t <= t_f``; the public
    :meth:`evaluate` validates ``t`` and ``order`` and holds ``start`` for ``t < 0``
    and ``end`` for ``t > t_f`` (all derivatives zero there).
    Angles in rad, times in s.

    Notes
    -----
    Abstract: build a concrete plan (:class:`~flexjoint.HOTP`, :func:`~flexjoint.quintic`,
    :class:`~flexjoint.Cubic`, :class:`~flexjoint.FlatnessTrajectory`,
    :class:`~flexjoint.ShapedTrajectory`, ...). Methods: :meth:`evaluate` (angle and
    derivatives), calling the plan (angle only); properties ``t_f`` [s], ``start`` and
    ``end`` [rad] (``eta0``/``etaf`` in the paper's notation).

    Examples
    --------
    >>> import flexjoint as fj
    >>> plan = fj.quintic(2.0, start=0.0, end=1.0)
    >>> isinstance(plan, fj.Trajectory)
    True
    >>> plan.evaluate([-1.0, 1.0, 3.0], order=1).tolist()   # held outside [0, t_f]
    [[0.0, 0.5, 1.0], [0.0, 0.9375, 0.0]]
    """

    #: highest derivative order a subclass can evaluate
    max_order: int = 6

    @property
    @abstractmethod
    def t_f(self) -> float:
        """Duration of the motion [s]."""

    @property
    @abstractmethod
    def start(self) -> float:
        """Value at t <= 0 [rad]."""

    @property
    @abstractmethod
    def end(self) -> float:
        """Value at t >= t_f [rad]."""

    # aliases in the paper's notation
    @property
    def eta0(self) -> float:
        """``start`` in the paper's notation η0 [rad]."""
        return self.start

    @property
    def etaf(self) -> float:
        """``end`` in the paper's notation η_f [rad]."""
        return self.end

    @abstractmethod
    def _evaluate_impl(self, t: np.ndarray, order: int) -> np.ndarray:
        """Return shape ``(order+1, *t.shape)`` for ``0 <= t <= t_f``."""

    def evaluate(self, t, order: int = 2) -> np.ndarray:
        """Position and derivatives up to ``order`` at times ``t``.

        Parameters
        ----------
        t : float or array_like
            Times [s] (finite; outside ``[0, t_f]`` the plan is held at rest).
        order : int, default 2
            Highest derivative, ``0 <= order <= max_order``.

        Returns
        -------
        numpy.ndarray, shape ``(order + 1, *np.shape(t))``
            Row ``k`` is the ``k``-th time derivative [rad/s^k].

        Raises
        ------
        InvalidParameterError
            ``order`` negative or above :attr:`max_order`, or non-finite times.

        Examples
        --------
        >>> import flexjoint as fj
        >>> fj.quintic(3.0, 0.0, 1.0).evaluate([0.0, 1.5, 3.0]).round(4).tolist()
        [[0.0, 0.5, 1.0], [0.0, 0.625, 0.0], [0.0, 0.0, 0.0]]
        """
        order = check_int("order", order, minimum=0)
        if order > self.max_order:
            from flexjoint.errors import InvalidParameterError

            raise InvalidParameterError(
                f"order must be <= {self.max_order} for {type(self).__name__}, got {order}"
            )
        t = check_array("t", t)
        tc = np.clip(t, 0.0, self.t_f)
        out = np.asarray(self._evaluate_impl(tc, order), dtype=float)
        before = t < 0.0
        after = t > self.t_f
        if np.any(before) or np.any(after):
            out = out.copy()
            out[0] = np.where(before, self.start, np.where(after, self.end, out[0]))
            if order >= 1:
                out[1:] = np.where(before | after, 0.0, out[1:])
        return out

    def __call__(self, t) -> np.ndarray:
        """Position only, shape ``np.shape(t)``."""
        return self.evaluate(t, order=0)[0]
