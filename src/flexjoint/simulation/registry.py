"""The backend registry of :func:`flexjoint.simulate`.

A backend is an object with ``name``, ``supports(problem) -> str | None`` (None when it runs
the problem, else the reason it does not) and ``__call__(problem) -> (t, y, info)``:
saved times ``t`` (N,), saved combined states ``y`` ``(N, *batch, 4n + n·n_states)`` and a dict
``info`` of statistics. ``info`` may carry ``"status"`` (int array over the batch,
:class:`flexjoint.simulation.result.Status`), ``"message"``, ``"signals"`` (arrays
``(N, *batch, n)`` of ``"u"`` and the controller signals computed in the kernel, so the driver
need not recompute them), ``"aux_lazy"`` (a callable returning the kernel's ``(τ, s, e1, e2)``
``(N, *batch, 4)`` at the saved states, called when ``u``/``tau``/``s`` are first read),
``"y_owned"`` (``y`` is a fresh array the result may keep without a copy) and
``"failed_step"``. A backend that :meth:`Backend.reduces` a problem returns per-run metrics
instead of histories (see there). Every backend must save at
``problem.save_times()`` (fixed-step) or on the same grid (adaptive, dense output).

``solver="auto"`` asks the registered backends, in :data:`AUTO_ORDER`, whether they
``supports()`` the problem and takes the first that does (:func:`select_backend`).
"""

from __future__ import annotations

from collections.abc import Callable

from flexjoint.errors import InvalidParameterError

__all__ = ["Backend", "register_backend", "unregister_backend", "available_backends", "get_backend",
           "select_backend", "AUTO_ORDER"]


class Backend:
    """Base class of integration backends (subclass, or wrap a function)."""

    name: str = "backend"
    #: fixed-step backends integrate the finite-time NTSMC well; adaptive ones crawl on it
    fixed_step: bool = True

    def supports(self, problem) -> str | None:  # noqa: ARG002 - default: everything
        """None when this backend runs ``problem``, else a one-line reason."""
        return None

    def reduces(self, problem) -> bool:  # noqa: ARG002 - default: never
        """True when this backend folds ``problem.reduce`` (the metrics of
        :mod:`flexjoint.simulation.reduce`) into its kernel: ``__call__`` then returns
        ``(None, None, info)`` with ``info["metrics"]`` ``(B, len(METRICS))`` (the runs of
        ``problem.runs``, or all), ``info["status"]``, ``info["t_fail"]`` and
        ``info["quantity"]``. Otherwise the driver runs the full problem and reduces it."""
        return False

    def __call__(self, problem):
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"<backend {self.name!r}>"


class _FunctionBackend(Backend):
    def __init__(self, name: str, fn: Callable, supports: Callable | None = None,
                 fixed_step: bool = True):
        self.name = name
        self._fn = fn
        self._supports = supports
        self.fixed_step = fixed_step
        self.__doc__ = fn.__doc__

    def supports(self, problem):
        return None if self._supports is None else self._supports(problem)

    def __call__(self, problem):
        return self._fn(problem)


_BACKENDS: dict[str, Backend] = {}

#: the order in which ``solver="auto"`` tries backends, per controller kind:
#: ``"adaptive"`` for Lipschitz laws (fixed-time NTSMC), ``"fixed"`` for non-Lipschitz ones
AUTO_ORDER = {
    "adaptive": ("dop853-compiled", "arm-compiled", "rk4-compiled", "rk4"),
    "fixed": ("rk4-compiled", "arm-compiled-rk4", "rk4"),
}


def register_backend(name_or_backend, backend: Callable | None = None, *,
                     overwrite: bool = False, supports: Callable | None = None,
                     fixed_step: bool = True) -> Backend:
    """Register a backend: ``register_backend(obj)`` for a :class:`Backend`, or
    ``register_backend(name, function, supports=..., fixed_step=...)``."""
    if isinstance(name_or_backend, Backend):
        obj = name_or_backend
    else:
        name = name_or_backend
        if not isinstance(name, str) or not name:
            raise InvalidParameterError(
                f"backend name must be a non-empty string, got {name!r}")
        if not callable(backend):
            raise InvalidParameterError(f"backend {name!r} must be callable, got {backend!r}")
        obj = _FunctionBackend(name, backend, supports, fixed_step)
    if obj.name in _BACKENDS and not overwrite:
        raise InvalidParameterError(
            f"backend {obj.name!r} is already registered; pass overwrite=True to replace it")
    _BACKENDS[obj.name] = obj
    return obj


def unregister_backend(name: str) -> None:
    """Remove a registered backend (e.g. one a test registered); unknown names are ignored."""
    _BACKENDS.pop(name, None)


def available_backends() -> tuple[str, ...]:
    """Names accepted by ``simulate(solver=...)`` (besides ``"auto"`` and ``"auto-fixed"``)."""
    return tuple(_BACKENDS)


def get_backend(name: str) -> Backend:
    if not isinstance(name, str) or name not in _BACKENDS:
        raise InvalidParameterError(
            f"solver must be one of 'auto', {', '.join(map(repr, _BACKENDS))}, got {name!r}")
    return _BACKENDS[name]


def select_backend(problem, requested: str = "auto") -> Backend:
    """The backend for ``problem``: the requested one (checked with ``supports``) or, for
    ``"auto"``, the first of :data:`AUTO_ORDER` that supports it (``"auto-fixed"``: the first
    fixed-step one, whatever the controller)."""
    if requested not in ("auto", "auto-fixed"):
        b = get_backend(requested)
        why = b.supports(problem)
        if why is not None:
            raise InvalidParameterError(f"solver {requested!r} cannot run this problem: {why}")
        return b
    adaptive = all(getattr(c, "prefers_adaptive", False) for c in problem.controllers)
    kind = "adaptive" if adaptive and requested == "auto" else "fixed"
    for name in AUTO_ORDER[kind]:
        b = _BACKENDS.get(name)
        if b is not None and b.supports(problem) is None:
            return b
    for b in _BACKENDS.values():                     # any backend that runs it
        if b.supports(problem) is None and (b.fixed_step or kind == "adaptive"):
            return b
    raise InvalidParameterError("no registered backend supports this problem")
