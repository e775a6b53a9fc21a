"""The simulation driver: true plant + controller (+ its internal states) + reference.

One entry point, :func:`simulate`, for the single joint and n-joint arms, one run or a batch.
The driver validates (:func:`~flexjoint.simulation.problem.build_problem`), picks a backend
(:func:`~flexjoint.simulation.registry.select_backend`), runs it, and builds one
:class:`~flexjoint.simulation.result.SimulationResult` (u, τ, s, errors reconstructed from the
saved states unless the backend returned them), so every backend yields the same result type.

Backends (``solver=``; :func:`available_backends`)
--------------------------------------------------
``"auto"`` (default)
    Asks the registered backends whether they ``supports()`` the problem, in the order of
    :data:`~flexjoint.simulation.registry.AUTO_ORDER`: an adaptive compiled integrator
    (``"dop853-compiled"`` with ``error_norm="rms5"``, rtol 5e-8, atol 5e-10, output every
    1 ms) for laws that are Lipschitz away from the surface (fixed-time NTSMC), a compiled
    fixed step (``"rk4-compiled"``) for non-Lipschitz laws (finite-time NTSMC), the numpy
    ``"rk4"`` for anything else. The backend used is ``metadata["integrator"]``, its
    options ``metadata["solver_options"]``. A single adaptive compiled run evaluates the
    law at the output times only when ``u``/``tau``/``s`` are first read (same values).
``"auto-fixed"``
    The same choice restricted to fixed-step backends (``"rk4-compiled"`` when it supports
    the problem, else ``"rk4"``): what studies use to keep one scheme for every controller.
``"rk4"``, ``"rk4-zoh"``
    numpy fixed-step RK4 (the readable reference) and the sampled controller (zero-order hold).
``"scipy"``
    :func:`scipy.integrate.solve_ivp` (``options={"scipy_method": ...}``): accuracy reference.
``"rk4-compiled"``, ``"rk4-zoh-compiled"``, ``"dopri-compiled"``, ``"dop853-compiled"``
    numba kernels of the single joint (:mod:`flexjoint.simulation.backends.compiled`).

Plant versus model
------------------
``plant`` is the true plant integrated (a sequence of JointParams: one per run); ``model``
(default: the plant) is what the controller believes (φ, ``τ = −B u``, eq. 18). A mismatch is
a robustness test (:mod:`flexjoint.studies.montecarlo` is built on this).
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import math
from contextlib import nullcontext
from typing import Any

import numpy as np

from flexjoint.errors import (
    InvalidParameterError,
    SimulationDivergedError,
    UnknownKeywordError,
    reject_unknown,
)
from flexjoint.models.plant import FlexibleJoint
from flexjoint.simulation import backends as _backends  # noqa: F401 - registers the backends
from flexjoint.simulation.problem import (
    FEEDFORWARD,
    INITIAL_CONDITIONS,
    SimulationProblem,
    SolverOptions,
    build_problem,
)
from flexjoint.simulation.reduce import as_reduce
from flexjoint.simulation.registry import select_backend
from flexjoint.simulation.result import STATUS_MESSAGES, SimulationResult, Status
from flexjoint.trajectories.base import Trajectory

__all__ = ["simulate", "describe_simulation", "ENVELOPE_RAD"]

#: defaults of the adaptive backends when ``solver="auto"`` picks one (``rtol``, ``atol``);
#: ``"dopri-compiled"`` at these keeps e1 within 5e-9 rad of a tight reference on the paper's
#: loop (up to 2.2e-8 on other plans, docs/performance.md)
_AUTO_ADAPTIVE_TOL = (5e-9, 5e-11)
#: what ``solver="auto"`` runs for the fixed-time law: ``"dop853-compiled"`` with the
#: RMS norm of its 5th-order estimate at these tolerances (e1 within 1.3e-9 rad of a tight
#: reference on 60 random plants x plans, 2.4e-9 on 41 plants of the paper's plan; 25 %
#: fewer right-hand sides than dopri at 5e-9, docs/performance.md)
_AUTO_DOP853 = {"rtol": 5e-8, "atol": 5e-10, "error_norm": "rms5"}
#: step budget of an adaptive backend chosen by "auto" before it falls back to a fixed step
_AUTO_MAX_STEPS = 50_000


#: keywords an earlier draft of simulate() took, and the one name of each concept now
_RENAMED = {"method": "'solver'",
            "gravity_compensation": "'feedforward' ('none', 'static', 'measured')",
            "plant": "the true plant as the first argument and the controller's model as "
                     "'model'"}


def _suggest_keywords(fn):
    """Unknown keyword arguments of ``fn`` raise :class:`UnknownKeywordError` naming the
    closest valid one (instead of Python's bare ``TypeError``)."""
    params = inspect.signature(fn).parameters
    names = frozenset(n for n, p in params.items() if p.kind is p.KEYWORD_ONLY
                      or p.kind is p.POSITIONAL_OR_KEYWORD)

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        for k in kwargs:
            if k not in names:
                if k in _RENAMED:
                    raise UnknownKeywordError(
                        f"unknown key {k!r} in {fn.__name__}(); did you mean {_RENAMED[k]}?")
                hint = ("; solver options go to options={...}" if k in SolverOptions.KEYS
                        else "")
                try:
                    reject_unknown([k], sorted(names), context=f"{fn.__name__}()",
                                   _error=UnknownKeywordError)
                except UnknownKeywordError as exc:
                    raise UnknownKeywordError(f"{exc}{hint}") from None
        return fn(*args, **kwargs)

    return wrapper


@_suggest_keywords
def simulate(plant, /, controller, reference, t_span=(0.0, 5.0), *, model=None, x0=None,
             initial_condition: str | None = None, feedforward: str = "none",
             disturbance=None, solver: str = "auto", dt: float | None = None,
             rtol: float | None = None, atol: float | None = None,
             save_every: int | None = None, max_abs_state: float | None = None,
             on_failure: str = "raise", reduce=None,
             options: dict | None = None) -> SimulationResult:
    """Simulate the closed loop: the true ``plant`` driven by ``controller`` tracking ``reference``.

    Parameters
    ----------
    plant : JointParams, sequence of JointParams, or Plant
        The true plant integrated: the single joint (eq. 2), one per batch member, or an
        n-joint arm (:class:`flexjoint.models.arm.ElasticJointArm`).
    controller : Controller or sequence of Controller
        A sequence (one type) makes a batch. One law per joint on the motor side.
    reference : Trajectory, sequence of Trajectory, or a joint-space plan
        Motor reference ϑ̃(t) (eq. 58 for the paper). A sequence makes a batch (single joint);
        an arm takes one plan evaluating to ``(order+1, *t.shape, n)``.
    t_span : (float, float)
        Start and end time [s].
    model : JointParams, sequence of JointParams, JointParamsBatch, or Plant, optional
        What the controller believes (φ, ``τ = −B u``, eq. 18). Default: the plant (for a
        batch of different plants, pass the nominal model, or one model per run as a
        sequence: a plant sweep whose controllers know their plant, single joint,
        ``feedforward="none"``).
    x0 : array_like (4n,) or (B, 4n), optional
        Explicit initial plant state (q, q̇, θ, θ̇). Controller states start at zero.
    initial_condition : {"rest_at_zero", "on_reference"}, optional
        Reading used when ``x0`` is not given (default ``"rest_at_zero"``: at rest at 0 rad,
        so e1(0) = ϑ̃(0), the paper's §4.2; ``"on_reference"``: motor at rest on ϑ̃(0), link at
        its static equilibrium).
    feedforward : {"none", "static", "measured"}
        What the motor tracks (:data:`~flexjoint.simulation.problem.FEEDFORWARD`): the plan
        (``"none"``, the paper's §4.2), the static eq. 18 command of the plan
        ``plan + K⁻¹ g(plan)`` (``"static"``), or eq. 18 with the measured link angle
        (``"measured"``, single joint, numpy backends).
    disturbance : Disturbance or sequence of Disturbance, optional
        Motor-side disturbance torque d(t) [N·m] (unknown to the controller; on every joint);
        a sequence gives one per batch member.
    solver : str
        ``"auto"`` (default) or a name of :func:`available_backends`.
    dt : float, optional
        Fixed step [s] of the fixed-step backends (adjusted down to divide the span; the
        value used is ``metadata["dt_s"]``) and output spacing of the adaptive ones.
        Default 1e-4 s (fixed step) / 1e-3 s (adaptive, chosen by ``"auto"``).
    rtol, atol : float, optional
        Tolerances of the adaptive backends (default 1e-10 / 1e-12; 5e-8 / 5e-10 with the
        ``"rms5"`` error norm when ``"auto"`` picks ``"dop853-compiled"``: e1 within ~3e-9
        rad of a tight reference on the paper's loop and on random plants and plans, see
        docs/performance.md; 5e-9 / 5e-11 for another adaptive backend).
    save_every : int, optional
        Keep every ``save_every``-th step (the last one is always kept). Default 1.
    max_abs_state : float, optional
        Divergence bound on every state (default 1e6).
    on_failure : {"raise", "flag"}
        ``"raise"`` (default): a failed run raises :class:`~flexjoint.errors.
        SimulationDivergedError`. ``"flag"``: its arrays are NaN from the failure on and
        ``result.status`` / ``result.success`` / ``result.message`` report it.
    reduce : None, True, Reduce or sequence of str, optional
        Keep per-run metrics instead of histories (:mod:`flexjoint.simulation.reduce`:
        ``True`` = every metric of :data:`~flexjoint.simulation.reduce.METRICS`, names =
        those, a :class:`~flexjoint.simulation.reduce.Reduce` = metrics, ``tol``, ``t_f``).
        The result's :attr:`~SimulationResult.metrics` holds them (arrays of the batch
        shape, floats for one run) with ``status``/``diverged``/``fallback_runs``; its
        histories are not kept. A backend that reduces inside its kernel does so (tested
        equal to :func:`~flexjoint.simulation.reduce.reduce_result`); any other runs the
        full problem and the driver reduces it.
    options : dict, optional
        Further solver options (:class:`~flexjoint.simulation.problem.SolverOptions`:
        ``max_steps``, ``n_threads``, ``scipy_method``, ...); unknown keys rejected by name.

    Returns
    -------
    SimulationResult
        Time histories (or, with ``reduce``, per-run metrics), status and metadata.

    Raises
    ------
    InvalidParameterError
        A bad argument, named with its value, the limit and the fix (e.g. ``t_span`` not
        increasing, an unknown ``solver``, or a continuous-time solver for a sampled
        controller).
    InvalidTypeError
        An argument of the wrong type (e.g. a plant that is not a JointParams or Plant).
    SimulationDivergedError
        ``on_failure="raise"`` and a run left ``max_abs_state`` or failed to integrate.

    Examples
    --------
    >>> import math
    >>> import flexjoint as fj
    >>> params = fj.JointParams.paper()
    >>> plan = fj.HOTP(0.0, 3.0, start=0.0, end=math.radians(10))
    >>> ctrl = fj.FixedTimeNTSMC(xi=0.35)          # sampled at 2 kHz
    >>> run = fj.simulate(params, ctrl, plan, (0.0, 4.0))
    >>> run.x.shape                                # (η, η̇, ϑ, ϑ̇) per step
    (8001, 4)
    >>> bool(abs(run.x[-1, 2] - plan.end) < 1e-6)  # motor on the goal
    True
    >>> red = fj.simulate(params, ctrl, plan, (0.0, 4.0), reduce=True)
    >>> round(red.metrics["peak_torque_Nm"], 2)    # metrics, no histories
    2.61
    >>> fj.simulate(params, ctrl, plan, (0.0, -1.0))
    Traceback (most recent call last):
    ...
    flexjoint.errors.InvalidParameterError: t_span must satisfy LO < HI, got LO=0.0 s, ...
    """
    if not isinstance(solver, str):
        raise InvalidParameterError(f"solver must be a string, got {solver!r}")
    if isinstance(x0, str):
        raise InvalidParameterError(
            f"x0 must be an array (4n,) or (B, 4n), got x0={x0!r}; readings go to "
            f"initial_condition= ({', '.join(map(repr, INITIAL_CONDITIONS))})")
    spec = as_reduce(reduce)
    user = {"dt": dt, "rtol": rtol, "atol": atol, "save_every": save_every,
            "max_abs_state": max_abs_state}
    opts = SolverOptions.from_mapping(options, **user)
    problem = build_problem(plant, controller, reference, t_span, model=model, x0=x0,
                            initial_condition=initial_condition, feedforward=feedforward,
                            disturbance=disturbance, options=opts, on_failure=on_failure)
    if spec is not None:
        problem = dataclasses.replace(problem, reduce=spec)
    result = _run(problem, solver, opts, user, options)
    if spec is None or result.reduced:
        return result
    return _reduced_result(problem, result, spec)


def _reduced_result(problem: SimulationProblem, result: SimulationResult, spec
                    ) -> SimulationResult:
    """The reduced result of a full one (the generic path: the driver reduces)."""
    from flexjoint.simulation.reduce import reduce_result

    metrics = reduce_result(result, spec)
    md = dict(result.metadata)
    md["reduce"] = {**spec.to_dict(), "where": "driver (numpy, simulation.reduce)"}
    return SimulationResult(None, None, None, metadata=md, status=result.status,
                            message=result.message, n_joints=result.n_joints,
                            fallback=result.fallback, metrics=metrics,
                            fallback_runs=result.fallback_runs, messages=result.messages)


def _run(problem: SimulationProblem, solver: str, opts: SolverOptions, user: dict,
         options) -> SimulationResult:
    """Run ``problem`` (sampling, backend choice, the auto policy and its fallback)."""
    asked = solver
    dt, save_every = user["dt"], user["save_every"]
    problem, solver = _sampling(problem, solver, dt, save_every, options)
    backend = select_backend(problem, solver)
    _check_models(problem, backend)
    if solver in ("auto", "auto-fixed") and not backend.fixed_step:
        base = opts
        adaptive = _auto_adaptive(problem, backend, opts, user, options)
        # run flagged: a run whose adaptive step collapsed is re-run with the fixed step
        # unless it had already left the envelope (then it diverged: no re-run hides it)
        flagged = adaptive if adaptive.on_failure == "flag" else dataclasses.replace(
            adaptive, on_failure="flag")
        if flagged.reduce is not None and backend.reduces(flagged):
            return _auto_reduced(problem, adaptive, backend, solver, base)
        when = ""
        try:
            t, y, info = backend(flagged)
        except SimulationDivergedError as exc:      # a backend that raises anyway
            if exc.quantity != "step size":
                raise
            when = "" if exc.time is None else f" at t={exc.time:.4g} s"
        else:
            st = _as_status(info, problem.batch_shape).reshape(-1)
            collapsed = (st == Status.MAX_STEPS) | (st == Status.STEP_UNDERFLOW)
            if collapsed.any():
                first, _m, _t = _envelope(problem, np.asarray(t, float),
                                          np.asarray(y)[..., :4 * problem.n_joints])
                if np.all(first[collapsed] >= 0):   # every collapse after a runaway:
                    collapsed[:] = False            # build_result reports DIVERGED
            if not collapsed.any():
                return build_result(adaptive, backend.name, t, y, info, requested=solver)
            when = f" at t={_first_failure_time(info, t):.4g} s"
        # the adaptive step collapsed (a non-Lipschitz point of the law): the fixed step is
        # the accurate choice there; the envelope check of build_result says whether the
        # re-run ran away, and the result names the fallback
        fixed = select_backend(problem, "auto-fixed")
        fallback = (f"{backend.name} stopped{when} (adaptive step collapsed); re-run "
                    f"with {fixed.name} at dt {base.dt:g} s")
        t, y, info = fixed(problem)
        return build_result(problem, fixed.name, t, y, info, requested=solver,
                            fallback=fallback)
    if problem.reduce is not None and backend.reduces(problem):
        _t, _y, info = backend(problem)
        return build_reduced(problem, backend.name, info, requested=asked)
    if problem.on_failure == "raise" and backend.fixed_step:
        # run flagged: a backend's own stop (a state past max_abs_state) after the run left
        # the envelope is reported as that runaway (its joint and time), as with "flag"
        flagged = dataclasses.replace(problem, on_failure="flag")
        if backend.supports(flagged) is None:
            t, y, info = backend(flagged)
            st = _as_status(info, problem.batch_shape)
            if np.any(st != 0):
                first, _m, _t = _envelope(problem, np.asarray(t, float),
                                          np.asarray(y)[..., :4 * problem.n_joints])
                if not np.any(first[st.reshape(-1) != 0] >= 0):
                    backend(problem)            # raises the backend's own error
            return build_result(problem, backend.name, t, y, info, requested=asked)
    t, y, info = backend(problem)
    return build_result(problem, backend.name, t, y, info, requested=asked)


#: the backends that take one controller model per run (``model=`` a sequence)
MODEL_BATCH_BACKENDS = ("rk4-compiled", "rk4-zoh-compiled", "dopri-compiled",
                        "dop853-compiled", "rk4", "rk4-zoh")


def _check_models(problem: SimulationProblem, backend) -> None:
    """A sequence of models is refused by a backend that packs one model."""
    if (isinstance(problem.model, FlexibleJoint) and problem.model.batched
            and backend.name not in MODEL_BATCH_BACKENDS):
        raise InvalidParameterError(
            f"solver {backend.name!r} takes one controller model, got a sequence of "
            f"{len(problem.model)} (model=); pass one model, or use one of "
            f"{', '.join(map(repr, MODEL_BATCH_BACKENDS))}")


def _auto_adaptive(problem: SimulationProblem, backend, opts: SolverOptions, user: dict,
                   options) -> SimulationProblem:
    """``problem`` with the defaults of the adaptive ``backend`` that "auto" chose (output
    grid, tolerances, step budget), unless the user set them."""
    given = set(options or {}) | {k for k, v in user.items() if v is not None}
    changes = {}
    if "dt" not in given:
        changes["dt"] = min(1e-3, problem.t1 - problem.t0)
    auto = (_AUTO_DOP853 if backend.name == "dop853-compiled" else
            dict(zip(("rtol", "atol"), _AUTO_ADAPTIVE_TOL, strict=True)))
    for k, v in auto.items():
        if k not in given:
            changes[k] = v
    if "max_steps" not in given:
        changes["max_steps"] = _AUTO_MAX_STEPS
    # the changes are the validated defaults above: no re-validation needed
    return _with_options(problem, _auto_options(opts, changes))


def describe_simulation(plant, /, controller, reference, t_span=(0.0, 5.0), *, model=None,
                        x0=None, initial_condition: str | None = None,
                        feedforward: str = "none", disturbance=None, solver: str = "auto",
                        dt: float | None = None, save_every: int | None = None,
                        reduce=None, options: dict | None = None) -> dict[str, Any]:
    """How :func:`simulate` would run these arguments, without running them: the backend,
    its step and output grid, the controller's sample time, whether ``reduce=`` is folded
    into the kernel (and which) or by the driver, and the auto fallback. For records
    (a study's identity and its ``integrators``) and estimates."""
    spec = as_reduce(reduce)
    user = {"dt": dt, "rtol": None, "atol": None, "save_every": save_every,
            "max_abs_state": None}
    opts = SolverOptions.from_mapping(options, **user)
    problem = build_problem(plant, controller, reference, t_span, model=model, x0=x0,
                            initial_condition=initial_condition, feedforward=feedforward,
                            disturbance=disturbance, options=opts)
    if spec is not None:
        problem = dataclasses.replace(problem, reduce=spec)
    problem, chosen = _sampling(problem, solver, dt, save_every, options)
    backend = select_backend(problem, chosen)
    out: dict[str, Any] = {"solver": backend.name, "requested": solver,
                           "sample_time_s": problem.sample_time}
    run = problem
    if chosen in ("auto", "auto-fixed") and not backend.fixed_step:
        run = _auto_adaptive(problem, backend, opts, user, options)
        fixed = select_backend(problem, "auto-fixed")
        out.update(rtol=run.rtol, atol=run.atol, max_steps=run.options.max_steps,
                   error_norm=run.options.error_norm, metric_grid_s=run.dt * run.save_every,
                   fallback=f"{fixed.name} at dt {problem.dt:g} s for the runs whose "
                            "adaptive step collapses")
    else:
        out["dt_s"] = run.dt
        out["metric_grid_s"] = run.dt * run.save_every
        if run.sample_time > 0:
            out["substeps"] = run.substeps
    if spec is not None:
        kern = getattr(backend, "reduces", None)
        if kern is not None and backend.reduces(run):
            from flexjoint.simulation.backends.compiled import REDUCE_KERNELS

            out["reduce"] = f"in the kernel ({REDUCE_KERNELS.get(backend.name, backend.name)})"
        else:
            out["reduce"] = "driver (full histories reduced by simulation.reduce)"
    return out


def _auto_reduced(problem: SimulationProblem, adaptive: SimulationProblem, backend,
                  requested: str, base: SolverOptions) -> SimulationResult:
    """The auto policy on a reducing adaptive backend: the runs whose adaptive step
    collapsed (and had not left the envelope: the kernel says DIVERGED then) are re-run
    with the fixed step, only those; the result names the fallback per run."""
    _t, _y, info = backend(adaptive)
    st = np.asarray(info["status"], dtype=np.int64)
    collapsed = (st == Status.MAX_STEPS) | (st == Status.STEP_UNDERFLOW)
    if not collapsed.any():
        return build_reduced(adaptive, backend.name, info, requested=requested)
    idx = np.flatnonzero(collapsed)
    fixed = select_backend(problem, "auto-fixed")
    tf = np.asarray(info["t_fail"], dtype=float)
    runs = (f" in {idx.size} of {st.size} runs (first: run {idx[0]})" if problem.batch_shape
            else "")
    fallback = (f"{backend.name} stopped at t={tf[idx[0]]:.4g} s (adaptive step collapsed)"
                f"{runs}; re-run with {fixed.name} at dt {base.dt:g} s")
    sub = dataclasses.replace(problem, runs=idx, on_failure="flag")
    if fixed.reduces(sub):
        _t, _y, sub_info = fixed(sub)
        m2, st2, tf2 = sub_info["metrics"], sub_info["status"], sub_info["t_fail"]
    else:                               # the fixed step keeps histories: reduce them here
        from flexjoint.simulation.reduce import METRICS, Reduce, reduce_result

        full_p = dataclasses.replace(problem, on_failure="flag", reduce=None)
        t, y, finfo = fixed(full_p)
        full = build_result(full_p, fixed.name, t, y, finfo, requested=requested)
        spec = problem.reduce
        red = reduce_result(full, Reduce(METRICS, spec.tol, spec.t_f))
        m2 = np.stack([np.asarray(red[k]).reshape(-1)[idx] for k in METRICS], axis=1)
        st2 = np.asarray(full.status).reshape(-1)[idx]
        tf2 = np.full(idx.size, np.nan)
    info = dict(info)
    m = np.array(info["metrics"])
    m[idx] = m2
    st = st.copy()
    st[idx] = st2
    tf = tf.copy()
    tf[idx] = tf2
    info.update(metrics=m, status=st, t_fail=tf, fallback_runs=int(idx.size))
    return build_reduced(adaptive, backend.name, info, requested=requested, fallback=fallback,
                         fallback_runs=collapsed.reshape(problem.batch_shape))


def _failure_text(code: int, t_fail: float, bound: float) -> str:
    what = {int(Status.DIVERGED): ("the loop diverged (it left the link envelope π rad, or a "
                                   f"state passed max_abs_state {bound:g})")}.get(
        code, STATUS_MESSAGES.get(Status(code), "failure") if code in iter(Status)
        else "failure")
    return what + ("" if not math.isfinite(t_fail) else f" at t={t_fail:.6g} s")


def build_reduced(problem: SimulationProblem, method: str, info, *,
                  requested: str | None = None, fallback: str | None = None,
                  fallback_runs=None) -> SimulationResult:
    """The reduced :class:`SimulationResult` of a reducing backend's ``info`` (its
    ``(B, 6)`` metrics, status and failure times)."""
    from flexjoint.simulation.reduce import METRICS

    info = dict(info)
    m = np.asarray(info.pop("metrics"), dtype=float)
    st = np.asarray(info.pop("status"), dtype=np.int64).reshape(-1)
    tf = np.asarray(info.pop("t_fail"), dtype=float).reshape(-1)
    shape = problem.batch_shape
    spec = problem.reduce
    metrics = {k: m[:, METRICS.index(k)].reshape(shape) for k in spec.metrics}
    bad = np.flatnonzero(st != 0)
    if bad.size:
        b = int(bad[0])
        first = (f"run {b}: " if shape else "") + _failure_text(
            int(st[b]), float(tf[b]), problem.max_abs_state)
        message = first if st.size == 1 else f"{bad.size} of {st.size} runs failed; first: " \
                                               f"{first}"
        info["message"] = message
    else:
        message = STATUS_MESSAGES[Status.SUCCESS]
    if problem.on_failure != "flag" and bad.size:
        raise SimulationDivergedError(
            message + (f" ({fallback})" if fallback else "") + "; pass on_failure='flag' to "
            "get the metrics of the other runs", time=float(tf[bad[0]]))
    if fallback:
        message = f"{message} (fallback: {fallback})"
        info["fallback"] = fallback
    failed = (st != 0).reshape(shape)
    where = info.pop("reduced_in", method)

    def md():
        d = _metadata(problem, method, requested, info, failed, fallback)
        d["reduce"] = {**spec.to_dict(), "where": f"in the kernel ({where})"}
        return d

    status = st.reshape(shape) if shape else np.array(int(st[0]))
    bound = problem.max_abs_state

    def messages():
        """Each run's message: success, or its failure (what and when), and the fallback."""
        if not shape:
            return np.array(message, dtype=object)
        out = np.full(st.size, STATUS_MESSAGES[Status.SUCCESS], dtype=object)
        for b in np.flatnonzero(st != 0):
            out[b] = f"run {b}: " + _failure_text(int(st[b]), float(tf[b]), bound)
        if fallback and fallback_runs is not None:
            for b in np.flatnonzero(np.asarray(fallback_runs, dtype=bool).reshape(-1)):
                out[b] = f"{out[b]} (fallback: {fallback})"
        return out.reshape(shape)

    return SimulationResult(None, None, None, metadata=md, status=status, message=message,
                            n_joints=problem.n_joints, fallback=fallback, metrics=metrics,
                            fallback_runs=fallback_runs, messages=messages)


#: backends that integrate a sampled (digital) controller: the zero-order hold between
#: samples (``"scipy"``: solve_ivp piecewise between the sample instants, the reference)
SAMPLED_BACKENDS = ("rk4-zoh-compiled", "arm-compiled-rk4", "rk4-zoh", "scipy", "digital")


def _sampling(problem: SimulationProblem, solver: str, dt, save_every, options):
    """``(problem, solver)`` for the controller's sample time: the sampled model (zero-order
    hold, RK4 substeps resolving the plant, ``dt = T_s/m``) when ``sample_time > 0``."""
    ts_all = {float(getattr(c, "sample_time", 0.0)) for c in problem.controllers}
    if len(ts_all) > 1:
        raise InvalidParameterError(
            f"the controllers of one batch must share sample_time, got {sorted(ts_all)} s")
    ts = ts_all.pop()
    span = problem.t1 - problem.t0
    if ts > span * (1.0 + 1e-12):
        raise InvalidParameterError(
            f"sample_time {ts:g} s is larger than the run's span {span:g} s; choose a sample "
            "time <= the span (0 = continuous)")
    if ts == 0.0:
        if solver in ("rk4-zoh", "rk4-zoh-compiled"):
            raise InvalidParameterError(
                f"solver {solver!r} samples the controller, whose sample_time is 0 "
                "(continuous); give the controller sample_time > 0 or use solver='auto'")
        return problem, solver
    if solver in ("auto", "auto-fixed"):
        order = (("rk4-zoh-compiled", "rk4-zoh", "digital")   # digital: interface, friction
                 if isinstance(problem.model, FlexibleJoint)
                 else ("arm-compiled-rk4", "rk4-zoh", "digital"))
        solver = "rk4-zoh"
        for name in order:
            b = _registry_get(name)
            if b is not None and b.supports(problem) is None:
                solver = name
                break
    elif solver not in SAMPLED_BACKENDS:
        raise InvalidParameterError(
            f"{solver} integrates the continuous loop but the controller is sampled "
            f"(sample_time {ts:g} s); pass sample_time=0 to the controller or solver='auto'")
    from flexjoint.simulation.problem import fastest_mode, substeps_for

    n = problem.n_joints
    q0 = np.asarray(problem.y0).reshape(-1, problem.y0.shape[-1])[0, :n]
    try:
        omega = fastest_mode(problem.plants if isinstance(problem.plant, FlexibleJoint)
                             else problem.plant, q0)
    except (AttributeError, TypeError, ValueError, np.linalg.LinAlgError):
        omega = 0.0             # a plant without K, B, M(q): substeps from dt alone
    n_samples = max(1, int(math.ceil(span / ts - 1e-9)))
    ts_eff = span / n_samples                  # adjusted down to divide the span, like dt
    m = 1 if solver == "scipy" else substeps_for(ts_eff, omega, dt)
    extra = problem.extra
    if hasattr(problem.plant, "arms") and solver != "scipy":
        # a batch of arms (ArmBatch): each arm's own substeps (what its single run uses),
        # the problem's grid is the finest; the arm backend steps each arm on its own
        rows = np.asarray(problem.y0).reshape(-1, problem.y0.shape[-1])
        per_run = tuple(substeps_for(ts_eff, fastest_mode(a, rows[i if rows.shape[0] > 1
                                                                   else 0, :n]), dt)
                        for i, a in enumerate(problem.plant.arms))
        m = max(per_run)
        extra = {**extra, "run_substeps": per_run}
    step = ts_eff / m
    changes: dict[str, Any] = {"dt": step}
    if save_every is None and "save_every" not in (options or {}):
        changes["save_every"] = m              # output at the samples
    new_opts = dataclasses.replace(problem.options, **changes)
    return dataclasses.replace(problem, options=new_opts, dt=step, n_steps=n_samples * m,
                               sample_time=ts_eff, substeps=m, extra=extra), solver


def _registry_get(name: str):
    from flexjoint.simulation.registry import available_backends, get_backend

    return get_backend(name) if name in available_backends() else None


#: (options, changes) -> the options "auto" runs with (a few entries: the defaults per backend)
_AUTO_OPTIONS: dict[tuple, tuple[SolverOptions, SolverOptions]] = {}


def _auto_options(opts: SolverOptions, changes: dict[str, Any]) -> SolverOptions:
    """``dataclasses.replace(opts, **changes)``, cached per (frozen) ``opts`` object."""
    key = (id(opts), *sorted(changes.items()))
    hit = _AUTO_OPTIONS.get(key)
    if hit is not None and hit[0] is opts:
        return hit[1]
    new = dataclasses.replace(opts, **changes)
    if len(_AUTO_OPTIONS) >= 64:
        _AUTO_OPTIONS.clear()
    _AUTO_OPTIONS[key] = (opts, new)
    return new


def _with_options(problem: SimulationProblem, opts: SolverOptions) -> SimulationProblem:
    """``problem`` on the grid and with the options of ``opts`` (no re-validation)."""
    span = problem.t1 - problem.t0
    n_steps = int(math.ceil(span / opts.dt - 1e-9))
    return dataclasses.replace(problem, options=opts, dt=span / n_steps, n_steps=n_steps)


def _first_failure_time(info, t) -> float:
    """The first time a flagged adaptive run stopped (its first NaN-free end), else t1."""
    fs = info.get("failed_step")
    t = np.asarray(t, float)
    if fs is None:
        return float(t[-1])
    return float(t[min(int(np.min(fs)), t.size - 1)]) if np.size(fs) else float(t[-1])


def _as_status(info, batch_shape) -> np.ndarray:
    st = info.get("status", 0)
    if not batch_shape and isinstance(st, (int, np.integer)):
        return np.array(st, dtype=np.int64)
    return np.broadcast_to(np.asarray(st, dtype=np.int64), batch_shape).copy()


#: the physical envelope of a run [rad]: a link whose error to its plan |q − q_d|, or a joint
#: whose deflection |q − θ|, grows by more than this beyond its value at t0 has run away (a
#: link a half turn off its plan, or a spring wound a half turn): status DIVERGED
ENVELOPE_RAD = math.pi


#: statuses the envelope check overrides with its DIVERGED message: a run that left the
#: envelope before it succeeded or failed otherwise (a step collapse, a state past
#: max_abs_state, a non-finite state: all later than the runaway) diverged when it left it
_ENVELOPE_OVERRIDES = (int(Status.SUCCESS), int(Status.NONFINITE), int(Status.DIVERGED),
                       int(Status.MAX_STEPS), int(Status.STEP_UNDERFLOW))


def _link_plan(problem: SimulationProblem, t) -> np.ndarray:
    """The link plan q_d at the saved times, broadcastable to ``(N, *batch, n)``."""
    n = problem.n_joints
    rows = []
    for tr in problem.trajectories:
        link = getattr(tr, "link_reference", None)      # a motor reference: its link plan
        r = np.asarray(link(t, 0) if link is not None else tr.evaluate(t, order=0))[0]
        rows.append(r[..., None] if n == 1 else r)
    if len(rows) == 1:
        r = rows[0]
        return r.reshape((t.size,) + (1,) * len(problem.batch_shape) + (n,))
    return np.stack(rows, axis=1)                        # a batch of plans: (N, B, n)


def _envelope(problem: SimulationProblem, t, x) -> tuple[np.ndarray, list[str], list]:
    """Runs that left the envelope: ``(first bad saved index per run, -1 if none; messages;
    times)``, over the flattened batch."""
    n = problem.n_joints
    q = x[..., :n]
    errs = (("link error |q − q_d|", np.abs(q - _link_plan(problem, t))),
            ("deflection |q − θ|", np.abs(q - x[..., 2 * n:3 * n])))
    nb = int(np.prod(problem.batch_shape, dtype=int))
    first = np.full(nb, -1, dtype=np.int64)
    msgs: list[str] = [""] * nb
    times: list = [None] * nb
    for what, e in errs:
        e = np.broadcast_to(e, x.shape[:-1] + (n,)).reshape(t.size, nb, n)
        lim = ENVELOPE_RAD + e[0]
        with np.errstate(invalid="ignore"):
            bad = e > lim                               # NaN (a flagged failure): not bad
        if not bad.any():
            continue
        for b in np.flatnonzero(bad.any(axis=(0, 2))):
            k, j = np.argwhere(bad[:, b])[0]
            if first[b] >= 0 and first[b] <= k:
                continue
            first[b] = k
            times[b] = float(t[k])
            joint = f"joint {j + 1}" if n > 1 else "the joint"
            run = f"run {b}: " if problem.batch_shape else ""
            msgs[b] = (f"{run}the loop diverged: {joint}'s {what} = {e[k, b, j]:.4g} rad "
                       f"exceeds the link envelope π rad (+ {e[0, b, j]:.3g} rad at t0) at "
                       f"t={t[k]:.6g} s")
    return first, msgs, times


def _nan_after(a, cut: dict[int, int], n_t: int) -> np.ndarray:
    """Copy of ``a`` (N, *batch, k) with run ``b`` NaN from saved index ``cut[b]`` on."""
    a = np.array(a, dtype=float)
    ab = a.reshape(n_t, -1, a.shape[-1])
    for b, k in cut.items():
        ab[k:, b] = np.nan
    return a


def build_result(problem: SimulationProblem, method: str, t, y, info, *,
                 requested: str | None = None, fallback: str | None = None
                 ) -> SimulationResult:
    """The :class:`SimulationResult` of a backend's ``(t, y, info)``.

    The derived histories (u, τ, s, errors, reference, disturbance) are computed from the
    saved states here, or lazily on first access when the backend says it can compute
    ``(τ, s)`` itself on demand (``info["aux_lazy"]``, a callable returning the kernel's
    ``(N, *batch, 4)`` aux array; the single-run compiled adaptive path). Both give the
    same values; a non-finite ``u``/``s`` raises :class:`~flexjoint.errors.
    SimulationDivergedError` when they are computed.
    """
    info = dict(info)
    n = problem.n_joints
    failed_step = info.pop("failed_step", None)
    signals = info.pop("signals", None)
    aux_lazy = info.pop("aux_lazy", None)
    owned = info.pop("y_owned", False)      # y is the backend's fresh array: no copy needed
    status = _as_status(info, problem.batch_shape)
    info.pop("status", None)
    message = info.pop("message", None)
    failed = (np.zeros(problem.batch_shape, dtype=bool) if failed_step is None
              else np.asarray(failed_step) <= problem.n_steps)
    if failed_step is not None:
        status = np.where(failed & (status == 0), int(Status.DIVERGED), status)
    nx = 4 * n
    t = np.asarray(t, float)
    # the physical envelope, checked once here whatever the backend: a run that left it is
    # DIVERGED (its arrays NaN from the first sample outside, like every flagged failure)
    first, env_msgs, env_times = _envelope(problem, t, y[..., :nx])
    if np.any(first >= 0):
        flat = status.reshape(-1)
        # a step collapse after the run left the envelope is a runaway too
        runs = [b for b in np.flatnonzero(first >= 0) if flat[b] in _ENVELOPE_OVERRIDES]
        if runs and problem.on_failure != "flag":
            b = runs[0]
            msg = env_msgs[b] + (f"; {fallback}" if fallback else "")
            backend = _registry_get(method)
            # a fixed step can run away by itself: its step is a fix as well as the gains
            step_fix = ("reduce dt, " if backend is None or backend.fixed_step
                        else "tighten rtol/atol, ")
            raise SimulationDivergedError(
                f"{msg}; {step_fix}check the gains against the plant (a robustness margin), "
                "or pass on_failure='flag' to get the result", time=env_times[b],
                quantity="link envelope")
        if runs:
            y = np.array(y)                             # never NaN a backend's buffer
            owned = True
            yb = y.reshape(t.size, -1, y.shape[-1])
            fl = failed.reshape(-1).copy()
            for b in runs:
                yb[first[b]:, b] = np.nan
                flat[b] = int(Status.DIVERGED)
                fl[b] = True
            failed = fl.reshape(problem.batch_shape)
            status = flat.reshape(status.shape)
            cut = {int(b): int(first[b]) for b in runs}
            if signals is not None:             # the kernel's τ, s: NaN from the runaway on
                signals = {k: _nan_after(v, cut, t.size) for k, v in signals.items()}
            if aux_lazy is not None:
                lazy_aux = aux_lazy

                def aux_lazy():
                    return _nan_after(lazy_aux(), cut, t.size)
            if True:
                bad = np.flatnonzero(status.ravel() != 0)
                message = (env_msgs[runs[0]] if status.size == 1 else
                           f"{bad.size} of {status.size} runs failed; first: "
                           f"{env_msgs[runs[0]]}")
    x = y[..., :nx]
    z = y[..., nx:]
    if message is None:
        bad = np.flatnonzero(status.ravel() != 0)
        message = (STATUS_MESSAGES[Status.SUCCESS] if not bad.size else
                   f"{bad.size} of {status.size} runs failed: "
                   f"{STATUS_MESSAGES.get(Status(int(status.ravel()[bad[0]])), 'failure')}")
    if problem.on_failure != "flag" and np.any(status != 0):
        raise SimulationDivergedError(message + (f" ({fallback})" if fallback else ""))
    per_run = _run_texts(status, env_msgs, fallback)
    if fallback:
        message = f"{message} (fallback: {fallback})"
        info = {**info, "fallback": fallback}
    # built on first access of result.metadata (the arguments are not modified afterwards)
    md = functools.partial(_metadata, problem, method, requested, info, failed, fallback)

    if aux_lazy is None:                # eager: everything now (a failure raises here)
        ref_part = _reference_part(problem, t, x, failed)
        law_part = _law_part(problem, t, x, z, ref_part.pop("_cmd"), signals, failed)
        derived = {**ref_part, **law_part}
        lazy = None
    else:
        derived = {}
        cache: dict[str, Any] = {}

        def lazy(name: str) -> dict[str, Any]:
            """The group of ``name``: the errors/reference/disturbance (numpy, from the
            plan) or the law's u/τ/s (the kernel's aux, computed on demand)."""
            if name in _LAW_GROUP:
                a = aux_lazy()
                return _law_part(problem, t, x, z, None,
                                 {"tau": a[..., 0:1], "s": a[..., 1:2]}, failed)
            if "ref" not in cache:
                cache["ref"] = _reference_part(problem, t, x, failed)
                cache["ref"].pop("_cmd")
            return cache["ref"]

    if not (owned and z.shape[-1] == 0):
        x = x.copy()    # the backend's buffer is shared or holds z too: x gets its own copy
    return SimulationResult(t=t, x=x, z=z.copy(), metadata=md, status=status,
                            message=message, n_joints=n, lazy=lazy, fallback=fallback,
                            messages=message if not problem.batch_shape else per_run,
                            **derived)


def _run_texts(status, env_msgs, fallback):
    """A callable giving each run's message of a full batch result: the envelope's text for
    a run that left it, the status text for another failure, success, and the fallback."""
    def texts():
        st = np.asarray(status).reshape(-1)
        out = np.full(st.size, STATUS_MESSAGES[Status.SUCCESS], dtype=object)
        for b in np.flatnonzero(st != 0):
            code = int(st[b])
            out[b] = env_msgs[b] or f"run {b}: " + (
                STATUS_MESSAGES.get(Status(code), "failure") if code in iter(Status)
                else "failure")
        if fallback:
            out = np.array([f"{m} (fallback: {fallback})" for m in out], dtype=object)
        return out.reshape(np.shape(status))
    return texts


#: the derived histories that need the control law (the rest needs the plan only)
_LAW_GROUP = ("u", "tau", "s", "signals")


def _reference_part(problem: SimulationProblem, t, x, failed) -> dict[str, Any]:
    """e1, e2, E, reference, disturbance (and the command ``_cmd`` (3, N, *batch, n))."""
    n = problem.n_joints
    ref = problem.reference(t)                          # (3, N, *refbatch, n)
    shape = (3, t.size, *problem.batch_shape, n)
    ref = ref.reshape(ref.shape[:2] + (1,) * (len(shape) - ref.ndim) + ref.shape[2:])
    ref = np.broadcast_to(ref, shape)
    with np.errstate(all="ignore") if np.any(failed) else nullcontext():
        cmd = np.broadcast_to(problem.command(x, ref), shape)
        e1 = cmd[0] - x[..., 2 * n:3 * n]
        e2 = cmd[1] - x[..., 3 * n:4 * n]
    E = x[..., 0:n] - x[..., 2 * n:3 * n]
    d = problem.disturbance_values(t)
    full = cmd
    if n == 1:                                          # the single-joint views
        e1, e2, E = (a[..., 0] for a in (e1, e2, E))
        cmd = cmd[..., 0]
    return {"e1": e1, "e2": e2, "E": E, "reference": np.array(cmd),
            "disturbance": np.asarray(d, float), "_cmd": full}


def _law_part(problem: SimulationProblem, t, x, z, cmd, signals, failed) -> dict[str, Any]:
    """u, τ, s and the controller's signals: from the backend's ``signals`` (τ, s), or the
    numpy law at the saved states tracking ``cmd``. Raises
    :class:`~flexjoint.errors.SimulationDivergedError` if u or s is not finite (outside the
    flagged failed runs)."""
    n = problem.n_joints
    with np.errstate(all="ignore") if np.any(failed) else nullcontext():
        if signals is None:
            zz = z.reshape((*z.shape[:-1], n, problem.n_states))
            u, tau, _zd, sig = problem.control(t, x, zz, cmd)
            u = np.broadcast_to(u, (t.size, *problem.batch_shape, n)).copy()
            tau = np.broadcast_to(tau, u.shape).copy()
            s = np.broadcast_to(sig.get("s", np.full(u.shape, np.nan)), u.shape).copy()
            sig = {k: np.broadcast_to(v, u.shape).copy() for k, v in sig.items()}
        else:
            _K, B = problem.model.motor_model()
            tau = np.asarray(signals["tau"])
            u = -tau / B
            s = np.asarray(signals["s"])
            sig = {"s": s, **{k: np.asarray(v) for k, v in signals.items()  # e.g. the
                              if k not in ("tau", "s")}}    # digital backend's estimates
    ok = np.isfinite(u) & np.isfinite(s) | failed[None, ..., None]
    if not np.all(ok):
        k = int(np.argwhere(~ok)[0][0])
        raise SimulationDivergedError(
            f"control input or sliding variable not finite at t={t[k]:.6g} s; reduce dt or "
            "choose other gains", time=float(t[k]), quantity="u")
    if n == 1:                                          # the single-joint views
        u, tau, s = (a[..., 0] for a in (u, tau, s))
        sig = {k: v[..., 0] for k, v in sig.items()}
    return {"u": u, "tau": tau, "s": s, "signals": sig}


#: ``to_dict()`` of recently used immutable model objects (JointParams, controllers):
#: id -> (object, dict); handed out as shallow copies (their values are numbers and strings)
_DICT_CACHE: dict[int, tuple[Any, dict]] = {}


def _as_dict(obj) -> dict[str, Any]:
    """``obj.to_dict()``, cached for frozen objects whose dict holds only scalars."""
    hit = _DICT_CACHE.get(id(obj))
    if hit is not None and hit[0] is obj:
        return dict(hit[1])
    d = obj.to_dict()
    if all(isinstance(v, (int, float, str, bool, type(None))) for v in d.values()):
        if len(_DICT_CACHE) >= 256:
            _DICT_CACHE.clear()
        _DICT_CACHE[id(obj)] = (obj, dict(d))
    return d


def _metadata(problem: SimulationProblem, method, requested, info, failed,
              fallback=None) -> dict[str, Any]:
    single = isinstance(problem.model, FlexibleJoint)
    ctrl_md = [_as_dict(c) for c in problem.controllers]
    dist_md = [q.to_dict() for q in problem.disturbances]
    ref_md = [_describe_trajectory(tr) for tr in problem.trajectories]
    if single:
        p = problem.params
        plant_md = [_as_dict(q) for q in problem.plants]
        plant_entry = plant_md if len(plant_md) > 1 else plant_md[0]
        if p is None:                           # one controller model per run
            model_md = [_as_dict(q) for q in problem.models]
            plant_is_model = all(q == m for q, m in zip(problem.plants, problem.models,
                                                        strict=True))
        else:
            model_md = _as_dict(p)
            plant_is_model = all(q == p for q in problem.plants)
    else:
        plant_entry = (problem.plant.to_dict() if hasattr(problem.plant, "to_dict")
                       else repr(problem.plant))
        model_md = (problem.model.to_dict() if hasattr(problem.model, "to_dict")
                    else repr(problem.model))
        plant_is_model = problem.model is problem.plant
    md = {
        "params": model_md,
        "controller_params": model_md,
        "model": model_md,
        "plant": plant_entry,
        "plant_is_model": plant_is_model,
        "n_joints": problem.n_joints,
        "controller": ctrl_md if len(ctrl_md) > 1 else ctrl_md[0],
        "reference": ref_md if len(ref_md) > 1 else ref_md[0],
        "feedforward": problem.feedforward,
        "tracked_reference": FEEDFORWARD[problem.feedforward],
        "initial_condition": problem.initial_condition,
        "initial_condition_reading": INITIAL_CONDITIONS.get(problem.initial_condition,
                                                            "explicit x0 given"),
        "x0": problem.y0[..., : 4 * problem.n_joints].tolist(),
        "integrator": method,
        "method_requested": method if requested is None else requested,
        "dt_s": problem.dt,
        "sample_time_s": problem.sample_time,
        "control": ("continuous" if problem.sample_time == 0.0 else
                    f"sampled: zero-order hold every {problem.sample_time:g} s, "
                    f"{problem.substeps} RK4 substeps per sample"),
        "substeps": problem.substeps,
        "n_steps": problem.n_steps,
        "save_every": problem.save_every,
        "t_span_s": [problem.t0, problem.t1],
        "rtol": problem.rtol,
        "atol": problem.atol,
        "max_abs_state": problem.max_abs_state,
        "solver_options": problem.options.to_dict(),
        "disturbance": dist_md if len(dist_md) > 1 else dist_md[0],
        "batch_shape": list(problem.batch_shape),
        "integrator_stats": info,
        "on_failure": problem.on_failure,
        "failed": failed.tolist(),
        "fallback": fallback,
        "envelope_rad": ENVELOPE_RAD,
    }
    if method == "scipy":
        md["scipy_method"] = problem.options.scipy_method
    if method == "dop853-compiled":
        md["error_norm"] = problem.options.error_norm
    return md


def _describe_trajectory(tr: Trajectory) -> dict[str, Any]:
    d: dict[str, Any] = {"type": type(tr).__name__, "repr": repr(tr), "t_f_s": tr.t_f,
                         "start_rad": getattr(tr, "start", None),
                         "end_rad": getattr(tr, "end", None)}
    if hasattr(tr, "eps6"):
        d["eps6"] = float(tr.eps6)
    for k in ("start_rad", "end_rad"):
        v = d[k]
        if isinstance(v, np.ndarray):
            d[k] = v.tolist()
    return d
