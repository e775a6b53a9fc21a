"""Compiled single-joint backends (numba kernels of :mod:`flexjoint._compiled.closed_loop`).

``"rk4-compiled"``
    The same fixed-step RK4 as ``"rk4"`` (same grid, same stage times, control law evaluated
    at every stage), compiled: equal to ``"rk4"`` to rounding (<= 1e-10 tested).
``"rk4-zoh-compiled"``
    The sampled (digital) controller of ``"rk4-zoh"``, compiled (tested equal).
``"dopri-compiled"``
    Adaptive Dormand-Prince 5(4) with ``rtol``/``atol`` (mixed RMS norm, as scipy), dense
    output on the ``dt`` grid, exact steps onto ``t_f`` and onto a disturbance step. The fast
    choice for the fixed-time NTSMC (``solver="auto"`` picks it); not for the finite-time
    NTSMC (non-Lipschitz: the step size collapses; use ``"rk4-compiled"``).
``"dop853-compiled"``
    Adaptive Dormand-Prince 8(5,3) (Hairer's coefficients and error norm, as scipy) with PI
    step-size control and 7th-order dense output. Faster on the nominal fixed-time run, but
    its error control can fail when a step straddles a zero crossing of the sliding variable
    (``sig(s)^0.9`` is not Lipschitz there). Prefer ``"dopri-compiled"``.

They run :class:`~flexjoint.trajectories.PolynomialTrajectory` references (HOTP, quintic,
cubic), the two NTSMC controllers, single-joint plants (one or one per run) and the
``"none"``/``"static"`` feed-forward; :meth:`CompiledBackend.supports` says why not otherwise.
Each run of a batch executes exactly the scalar code of a single run (``numba.prange``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexjoint.control.base import Controller
from flexjoint.control.finite_time import FiniteTimeNTSMC
from flexjoint.control.fixed_time import FixedTimeNTSMC
from flexjoint.errors import InvalidParameterError, SimulationDivergedError
from flexjoint.models.disturbance import Disturbance, DisturbanceBatch
from flexjoint.models.params import JointParams, JointParamsBatch
from flexjoint.models.plant import FlexibleJoint
from flexjoint.simulation.backends.digital_gate import needs_digital
from flexjoint.simulation.registry import Backend, register_backend
from flexjoint.simulation.result import Status  # noqa: F401
from flexjoint.trajectories.base import Trajectory
from flexjoint.trajectories.polynomial import PolynomialTrajectory

__all__ = [
    "COMPILED_METHODS",
    "CompiledBackend",
    "pack_plant",
    "pack_reference",
    "pack_controller",
    "pack_disturbance",
    "break_points",
    "compiled_supports",
    "run_packed",
    "pack_runs",
    "failure_error",
    "aux_of",
    "pack_comb_disturbances",
    "REDUCE_KERNELS",
]

#: the compiled single-joint backends of :func:`flexjoint.simulate`
COMPILED_METHODS = ("dopri-compiled", "dop853-compiled", "rk4-compiled", "rk4-zoh-compiled")
_FIXED_STEP = ("rk4-compiled", "rk4-zoh-compiled")

_NO_DISTURBANCE = Disturbance.none()
_STATE_NAMES = ("eta", "eta_dot", "theta", "theta_dot", "controller state z", "tau_m",
                "step size")


# ---------------------------------------------------------------------------------------------
# packing the model objects into the kernels' flat arrays
# ---------------------------------------------------------------------------------------------
def pack_plant(params: JointParams, model: JointParams | None = None) -> np.ndarray:
    """``(K, J_m, J_l, Mgl, K̂, Ĵ_m)``: the plant, then the controller's model (default: same)."""
    if not isinstance(params, JointParams):
        raise InvalidParameterError(
            f"params must be a JointParams, got {type(params).__name__}; use JointParams.paper()"
        )
    m = params if model is None else model
    if not isinstance(m, JointParams):
        raise InvalidParameterError(
            f"controller_params must be a JointParams or None, got {type(m).__name__}"
        )
    return np.array([params.K, params.J_m, params.J_l, params.Mgl, m.K, m.J_m], dtype=float)


def pack_reference(traj: Trajectory, *, width: int = 0, gravity_g: float = 0.0
                   ) -> tuple[np.ndarray, np.ndarray]:
    """``(refc (3, m), refs (5,))`` of a polynomial plan (:mod:`flexjoint._compiled.closed_loop`).

    ``gravity_g = Mgl/K`` switches on the eq.-18 compensated reference (0: track the plan).
    """
    if not isinstance(traj, PolynomialTrajectory):
        raise InvalidParameterError(
            f"the compiled backends support PolynomialTrajectory references (HOTP, quintic, "
            f"Cubic), got {type(traj).__name__}; use method='rk4' (numpy) for this reference"
        )
    c = traj.coefficients
    n = c.size
    m = max(n, int(width))
    # derivative coefficients exactly as numpy.polynomial.polynomial.polyder forms them
    # (``der[j-1] = j * c[j]``, the same rounded products)
    d1 = c[1:] * np.arange(1, n) if n > 1 else np.zeros(1)
    d2 = d1[1:] * np.arange(1, n - 1) if n > 2 else np.zeros(1)
    refc = np.zeros((3, m))
    refc[0, :n] = c
    refc[1, : d1.size] = d1
    refc[2, : d2.size] = d2
    refs = np.array([traj.t_f, traj.start, traj.end, float(gravity_g), traj.amplitude])
    return refc, refs


def pack_controller(ctrl: Controller) -> np.ndarray:
    """The 9 kernel gains of a fixed-time or finite-time NTSMC (``gains[0]`` = kind)."""
    if isinstance(ctrl, FixedTimeNTSMC):
        a, b = ctrl.fe1_coefficients
        return np.array([0.0, ctrl.alpha, ctrl.xi, a, b, ctrl.c, ctrl.alpha_s, ctrl.k_s,
                         math.log(ctrl.xi)])
    if isinstance(ctrl, FiniteTimeNTSMC):
        return np.array([1.0, ctrl.q1, ctrl.q2, ctrl.alpha1, ctrl.alpha2, ctrl.kappa1,
                         ctrl.kappa2, ctrl.omega, 0.0])
    raise InvalidParameterError(
        f"the compiled backends support FixedTimeNTSMC and FiniteTimeNTSMC, got "
        f"{type(ctrl).__name__}; use method='rk4' (numpy) for this controller"
    )


def pack_disturbance(dist: Disturbance | None, *, width: int = 0) -> tuple[np.ndarray, float]:
    """``(dist array, step_time)``; ``step_time = inf`` when there is no step."""
    if dist is None:
        dist = Disturbance.none()
    if not isinstance(dist, Disturbance):
        raise InvalidParameterError(
            f"disturbance must be a Disturbance or None, got {type(dist).__name__}"
        )
    a, w, p = dist.sin_amplitudes, dist.sin_frequencies, dist.sin_phases
    n = max(a.size, int(width))
    arr = np.zeros(2 + 3 * n)
    arr[0] = dist.step_amplitude
    arr[1] = dist.step_time
    arr[2: 2 + 3 * a.size: 3] = a
    arr[3: 3 + 3 * a.size: 3] = w
    arr[4: 4 + 3 * a.size: 3] = p
    step_time = dist.step_time if dist.step_amplitude != 0.0 else math.inf
    return arr, float(step_time)


def break_points(t0: float, t1: float, trajectory: Trajectory, step_time: float) -> np.ndarray:
    """Times in ``(t0, t1)`` where the closed-loop right-hand side is not smooth.

    The start ``t = 0`` and end ``t_f`` of the plan (jerk jumps) and a disturbance step.
    """
    cand = {0.0, float(trajectory.t_f), float(step_time)}
    return np.array(sorted(c for c in cand if t0 < c < t1), dtype=float)


# ---------------------------------------------------------------------------------------------
# running the kernels
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class _Packed:
    plants: np.ndarray      # (B, 6)
    refcs: np.ndarray       # (B, 3, m)
    refss: np.ndarray       # (B, 5)
    gains: np.ndarray       # (B, 9)
    dists: np.ndarray       # (B, 2+3n)
    step_times: np.ndarray  # (B,)
    breaks: np.ndarray      # (B, nb)
    n_breaks: np.ndarray    # (B,) int64
    y0: np.ndarray          # (B, 5)


#: packed single runs by the identity of their (immutable) model objects: plant, model,
#: plan, controller, disturbance, span, feed-forward -> (the objects, the packed arrays).
#: The entry holds the objects, so their ids are not reused while cached. The kernels only
#: read the packed arrays.
_PACK_CACHE: dict[tuple, tuple[tuple, _Packed]] = {}
_PACK_CACHE_SIZE = 64


def pack_runs(plants, models, trajs, ctrls, dists, y0, t0, t1, gravity) -> _Packed:
    """The kernels' arrays of ``B = y0.shape[0]`` runs (sequences of one or ``B`` each)."""
    B = y0.shape[0]
    if B == 1 and len(plants) == len(models) == len(trajs) == len(ctrls) == len(dists) == 1:
        objs = (plants[0], models[0], trajs[0], ctrls[0], dists[0])
        key = (*map(id, objs), float(t0), float(t1), bool(gravity))
        hit = _PACK_CACHE.get(key)
        if hit is None or any(a is not b for a, b in zip(hit[0], objs, strict=True)):
            pk = _pack_runs(plants, models, trajs, ctrls, dists, np.zeros((1, 5)), t0, t1,
                            gravity)
            if len(_PACK_CACHE) >= _PACK_CACHE_SIZE:
                _PACK_CACHE.clear()
            _PACK_CACHE[key] = hit = (objs, pk)
        pk = hit[1]
        Y = np.zeros((1, 5))
        Y[:, : y0.shape[1]] = y0
        return _Packed(pk.plants, pk.refcs, pk.refss, pk.gains, pk.dists, pk.step_times,
                       pk.breaks, pk.n_breaks, Y)
    return _pack_runs(plants, models, trajs, ctrls, dists, y0, t0, t1, gravity)


def _pack_runs(plants, models, trajs, ctrls, dists, y0, t0, t1, gravity) -> _Packed:
    B = y0.shape[0]
    width = max(t.coefficients.size for t in trajs)
    nsin = max(d.sin_amplitudes.size for d in dists)
    P = np.empty((B, 6))
    RC = np.empty((B, 3, width))
    RS = np.empty((B, 5))
    G = np.empty((B, 9))
    D = np.empty((B, 2 + 3 * nsin))
    ST = np.empty(B)
    brks = []
    for i in range(B):
        p = plants[i if len(plants) > 1 else 0]
        m = models[i if len(models) > 1 else 0]
        tr = trajs[i if len(trajs) > 1 else 0]
        P[i] = pack_plant(p, m)
        RC[i], RS[i] = pack_reference(tr, width=width,
                                      gravity_g=(m.Mgl / m.K) if gravity else 0.0)
        G[i] = pack_controller(ctrls[i if len(ctrls) > 1 else 0])
        D[i], ST[i] = pack_disturbance(dists[i if len(dists) > 1 else 0], width=nsin)
        brks.append(break_points(t0, t1, tr, ST[i]))
    nb = max(1, max(b.size for b in brks))
    BR = np.zeros((B, nb))
    NB = np.zeros(B, dtype=np.int64)
    for i, b in enumerate(brks):
        BR[i, : b.size] = b
        NB[i] = b.size
    Y = np.zeros((B, 5))
    Y[:, : y0.shape[1]] = y0
    return _Packed(P, RC, RS, G, D, ST, BR, NB, Y)


def run_packed(pk: _Packed, *, method: str, t0: float, t1: float, dt: float, n_steps: int,
                keep: np.ndarray | None, t_eval: np.ndarray, rtol: float, atol: float,
                max_abs_state: float, max_steps: int, n_threads: int | None,
                aux: bool = True, error_norm: str = "hairer", hold: int = 1):
    """Run every packed run; returns ``(y (B,N,5), aux (B,N,4), status, t_fail, qty, n_rhs)``.

    ``aux=False`` (a single adaptive run only): the kernel skips the law evaluation at the
    output times and ``aux`` has no rows (:func:`aux_of` computes it later, bit for bit).
    ``error_norm`` (``"hairer"`` or ``"rms5"``) selects the error estimate of
    ``"dop853-compiled"`` (:func:`flexjoint._compiled.closed_loop.dop853_integrate`).
    """
    from flexjoint._compiled import closed_loop as K

    B = pk.y0.shape[0]
    N = t_eval.size
    out_y = np.full((B, N, 5), np.nan)
    skip_aux = not aux and B == 1 and method not in _FIXED_STEP
    out_aux = np.empty((B, 0, 4)) if skip_aux else np.full((B, N, 4), np.nan)
    status = np.zeros(B, dtype=np.int64)
    t_fail = np.zeros(B)
    qty = np.full(B, -1, dtype=np.int64)
    n_rhs = np.zeros(B, dtype=np.int64)
    if B == 1:
        # the single-run path calls the scalar integrator directly (no thread pool)
        if method in _FIXED_STEP:
            args = (pk.plants[0], pk.refcs[0], pk.refss[0], pk.gains[0], pk.dists[0],
                    pk.step_times[0], pk.y0[0], t0, dt, n_steps, keep, max_abs_state,
                    out_y[0], out_aux[0])
            r = (K.rk4_integrate(*args) if method == "rk4-compiled" else
                 K.rk4_zoh_integrate(*args, int(hold)))
        else:
            args = (pk.plants[0], pk.refcs[0], pk.refss[0], pk.gains[0], pk.dists[0],
                    pk.step_times[0], pk.y0[0], t0, t1, t_eval,
                    pk.breaks[0, : pk.n_breaks[0]], rtol, atol, 0.0, math.inf, max_steps,
                    max_abs_state, out_y[0], out_aux[0])
            if method == "dop853-compiled":
                r = K.dop853_integrate(*args, K.DOP853_NORM_RMS5 if error_norm == "rms5"
                                       else K.DOP853_NORM_HAIRER, K.DIST_DIRECT)
            else:
                r = K.dopri5_integrate(*args)
        status[0], t_fail[0], qty[0], n_rhs[0] = r[0], r[1], r[2], r[3]
        return out_y, out_aux, status, t_fail, qty, n_rhs
    import numba

    old = numba.get_num_threads()
    if n_threads is not None:
        numba.set_num_threads(min(int(n_threads), K.max_threads()))
    try:
        if method in _FIXED_STEP:
            args = (pk.plants, pk.refcs, pk.refss, pk.gains, pk.dists, pk.step_times, pk.y0,
                    t0, dt, n_steps, keep, max_abs_state, out_y, out_aux, status, t_fail, qty,
                    n_rhs)
            if method == "rk4-compiled":
                K.rk4_batch(*args)
            else:
                K.rk4_zoh_batch(*args, int(hold))
        else:
            batch = (K.dopri5_batch if method != "dop853-compiled" else
                     K.dop853_rms5_batch if error_norm == "rms5" else K.dop853_batch)
            batch(pk.plants, pk.refcs, pk.refss, pk.gains, pk.dists, pk.step_times, pk.y0,
                  t0, t1, t_eval, pk.breaks, pk.n_breaks, rtol, atol, 0.0, math.inf,
                  max_steps, max_abs_state, out_y, out_aux, status, t_fail, qty, n_rhs)
    finally:
        numba.set_num_threads(old)
    return out_y, out_aux, status, t_fail, qty, n_rhs


def aux_of(pk: _Packed, t_eval: np.ndarray, out_y: np.ndarray) -> np.ndarray:
    """``(τ, s, e1, e2)`` ``(N, 4)`` of the single packed run at its saved states ``out_y``
    ``(N, 5)`` (NaN rows where the state is not finite), as the kernel's ``out_aux``."""
    from flexjoint._compiled import closed_loop as K

    a = np.empty((t_eval.size, 4))
    K.aux_eval(t_eval, out_y, pk.plants[0], pk.refcs[0], pk.refss[0], pk.gains[0],
               pk.dists[0], a)
    return a


def failure_error(method, status, t_fail, qty, index, dt, rtol) -> SimulationDivergedError:
    from flexjoint._compiled.closed_loop import (
        STATUS_MAX_STEPS,
        STATUS_MESSAGES,
        STATUS_STEP_UNDERFLOW,
    )

    st = int(status)
    name = _STATE_NAMES[int(qty)] if 0 <= int(qty) < len(_STATE_NAMES) else "state"
    where = "" if index is None else f" (batch run {index})"
    if st in (STATUS_MAX_STEPS, STATUS_STEP_UNDERFLOW):
        fix = ("the loop is non-Lipschitz or discontinuous here: use method='rk4-compiled' "
               f"(fixed step) or loosen rtol (now {rtol:g})")
    else:
        fix = (f"reduce dt (now {dt:g} s) or the tolerances, cross-check with method='scipy', "
               "or choose gentler gains")
    return SimulationDivergedError(
        f"{method} simulation failed at t={float(t_fail):.6g} s{where}: "
        f"{STATUS_MESSAGES.get(st, 'failure')} ({name}); {fix}",
        time=float(t_fail), quantity=name,
    )


# ---------------------------------------------------------------------------------------------
# simulate() backends
# ---------------------------------------------------------------------------------------------
def _unsupported(problem) -> str | None:
    """None when the compiled kernels run ``problem`` exactly as the numpy backends would."""
    if (why := needs_digital(problem)) is not None:     # a digital interface or friction
        return why
    if not isinstance(problem.plant, FlexibleJoint) or not isinstance(problem.model,
                                                                       FlexibleJoint):
        return "the compiled kernels simulate the single joint (JointParams plants) only"
    if problem.feedforward == "measured":
        return ("feedforward='measured' (eq. 18 with the measured link angle) is not "
                "compiled; use solver='rk4' (numpy)")
    if any(type(c) not in (FixedTimeNTSMC, FiniteTimeNTSMC) for c in problem.controllers):
        return ("the compiled kernels implement FixedTimeNTSMC and FiniteTimeNTSMC only; use "
                "solver='rk4' (numpy) for this controller")
    if not all(isinstance(tr, PolynomialTrajectory)
               and type(tr).evaluate is PolynomialTrajectory.evaluate
               for tr in problem.trajectories):
        return ("the compiled kernels take PolynomialTrajectory references (HOTP, quintic, "
                "Cubic); use solver='rk4' (numpy) for this reference")
    return None


def compiled_supports(problem) -> bool:
    """Whether the compiled kernels run ``problem`` (a :class:`SimulationProblem`)."""
    return _unsupported(problem) is None


class CompiledBackend(Backend):
    """One of :data:`COMPILED_METHODS` as a :func:`flexjoint.simulate` backend."""

    def __init__(self, method: str):
        self.name = method
        self.fixed_step = method in _FIXED_STEP
        self.__doc__ = f"simulate() backend {method!r} (compiled single-joint kernels)."

    def supports(self, problem) -> str | None:
        return _unsupported(problem)

    def reduces(self, problem) -> bool:
        return (problem.reduce is not None and _unsupported(problem) is None
                and _reduce_unsupported(problem, self.name) is None)

    def __call__(self, problem):
        method = self.name
        if problem.reduce is not None and self.reduces(problem):
            return _run_reduced(problem, method)
        B = int(np.prod(problem.batch_shape)) if problem.batch_shape else 1
        nz = problem.n_states
        y0 = problem.y0.reshape(B, 4 + nz)
        # true plant(s) vs the controller's model, per-run disturbances (one or B each)
        pk = pack_runs(problem.plants, problem.models, problem.trajectories,
                       problem.controllers, problem.disturbances, y0, problem.t0, problem.t1,
                       problem.feedforward == "static")
        keep_steps = problem.save_indices()
        keep = keep_steps.astype(np.int64)
        t_eval = problem.t0 + keep_steps * problem.dt       # = problem.save_times()
        if not self.fixed_step:     # t0 + n·dt may round 1 ulp past t1: the adaptive solvers
            t_eval = np.minimum(t_eval, problem.t1)   # stop at t1 and would skip that row
        opts = problem.options
        # one adaptive run: (τ, s) at the output times computed on first access of the result
        lazy = B == 1 and not self.fixed_step
        out_y, aux, status, t_fail, qty, n_rhs = run_packed(
            pk, method=method, t0=problem.t0, t1=problem.t1, dt=problem.dt,
            n_steps=problem.n_steps, keep=keep, t_eval=t_eval, rtol=opts.rtol,
            atol=opts.atol, max_abs_state=opts.max_abs_state, max_steps=opts.max_steps,
            n_threads=opts.n_threads, aux=not lazy, error_norm=opts.error_norm,
            hold=problem.substeps)
        bad = np.flatnonzero(status != 0)
        if bad.size and problem.on_failure != "flag":
            i = int(bad[0])
            raise failure_error(method, status[i], t_fail[i], qty[i],
                                i if problem.batch_shape else None, problem.dt, opts.rtol)
        if B == 1 and not problem.batch_shape:
            y = out_y[0, :, : 4 + nz]       # (N, 4+nz): a view of the fresh buffer (owned)
        else:
            y = np.moveaxis(out_y[:, :, : 4 + nz], 0, 1)      # (N, B, 4+nz)
            y = y.reshape((t_eval.size, *problem.batch_shape, 4 + nz))
        info = {"backend": method, "n_rhs_evaluations": int(n_rhs.sum()), "y_owned": True,
                "status": status.reshape(problem.batch_shape) if problem.batch_shape
                else int(status[0])}
        if bad.size:
            i = int(bad[0])
            info["message"] = str(failure_error(method, status[i], t_fail[i], qty[i],
                                                i if problem.batch_shape else None,
                                                problem.dt, opts.rtol))
        if lazy:
            ys = out_y[0]
            shape = (t_eval.size, *problem.batch_shape, 4)
            info["aux_lazy"] = lambda: aux_of(pk, t_eval, ys).reshape(shape)
        elif not self.fixed_step:
            # the kernel's (τ, s) at the output times: no numpy re-evaluation needed
            a = np.moveaxis(aux, 0, 1).reshape((t_eval.size, *problem.batch_shape, 4))
            info["signals"] = {"tau": a[..., 0:1], "s": a[..., 1:2]}
        if problem.on_failure == "flag":
            # first saved index that is missing (NaN from the failure on), as a step index
            fs = np.full(B, problem.n_steps + 1, dtype=np.int64)
            for i in bad:
                late = np.flatnonzero(np.isnan(out_y[i, :, 0]))
                fs[i] = keep_steps[late[0]] if late.size else problem.n_steps
            info["failed_step"] = fs.reshape(problem.batch_shape)
        if self.fixed_step:
            info["n_steps"] = int(problem.n_steps)
        if method == "rk4-zoh-compiled":
            info["control"] = (f"zero-order hold, sample time {problem.substeps * problem.dt:g}"
                               f" s ({problem.substeps} RK4 substeps)")
            if problem.substeps > 1:
                # the applied (held) torque and the sample's s between samples (with one
                # substep every saved row is a sample: the driver's law there is the same)
                a = np.moveaxis(aux, 0, 1).reshape((t_eval.size, *problem.batch_shape, 4))
                info["signals"] = {"tau": a[..., 0:1], "s": a[..., 1:2]}
        return t_eval, y, info


# ---------------------------------------------------------------------------------------------
# in-kernel reduction (simulate(..., reduce=...)): the study kernels fold the metrics of
# flexjoint.simulation.reduce while integrating; nothing but (B, 6) metrics leaves the kernel
# ---------------------------------------------------------------------------------------------
#: the study kernel of each method that reduces in its kernel
REDUCE_KERNELS = {"rk4-compiled": "study_kernels.study_rk4_batch",
                  "dop853-compiled": "study_kernels.study_dop853_batch",
                  "rk4-zoh-compiled": "lanes.study_zoh_batch_lanes"}


def pack_comb_disturbances(dists, B: int) -> tuple[np.ndarray, np.ndarray] | None:
    """The study kernels' comb rows ``(B, 9 + 2M)`` and step times ``(B,)`` of the
    disturbances (one shared or ``B``: a sequence of :class:`~flexjoint.Disturbance` or a
    :class:`~flexjoint.models.disturbance.DisturbanceBatch`), or None when one is not a
    step + one sinusoid + equal-amplitude sinusoids on equally spaced frequencies (relative
    1e-12; the :func:`~flexjoint._compiled.study_kernels.pack_comb` form of the studies'
    noise). Cached per disturbance object (the driver asks several times per call)."""
    key = id(dists)
    hit = _COMB_CACHE.get(key)
    if hit is not None and hit[0] is dists:
        packed = hit[1]
    else:
        packed = (_comb_columns(dists) if isinstance(dists, DisturbanceBatch)
                  else _comb_rows(dists))
        if len(_COMB_CACHE) >= 8:
            _COMB_CACHE.clear()
        _COMB_CACHE[key] = (dists, packed)
    if packed is None:
        return None
    D, ST = packed
    if D.shape[0] == 1 and B > 1:
        return np.repeat(D, B, axis=0), np.repeat(ST, B)
    return D.copy(), ST.copy()


#: id(disturbances) -> (the object, its packed comb rows); the entry keeps the object alive
_COMB_CACHE: dict[int, tuple[object, tuple[np.ndarray, np.ndarray] | None]] = {}
#: the comb rows' head (:data:`flexjoint._compiled.closed_loop._COMB_HEAD`, tested equal)
COMB_HEAD = 9


def _comb_rows(dists) -> tuple[np.ndarray, np.ndarray] | None:
    """:func:`pack_comb_disturbances` of a sequence of Disturbance objects (row by row)."""
    rows = []
    for d in dists:
        a, w, p = d.sin_amplitudes, d.sin_frequencies, d.sin_phases
        m = max(0, a.size - 1)
        if m:
            an = a[1:]
            wn = w[1:]
            if not np.all(an == an[0]):
                return None
            dw = (wn[-1] - wn[0]) / (m - 1) if m > 1 else 0.0
            if m > 2 and not np.allclose(np.diff(wn), dw, rtol=1e-12, atol=0.0):
                return None
        rows.append((d, m))
    M = max(m for _d, m in rows)
    D = np.zeros((len(rows), COMB_HEAD + 2 * M))
    ST = np.empty(len(rows))
    for i, (d, m) in enumerate(rows):
        a, w, p = d.sin_amplitudes, d.sin_frequencies, d.sin_phases
        D[i, 0] = d.step_amplitude
        D[i, 1] = d.step_time
        if a.size:
            D[i, 2:5] = a[0], w[0], p[0]
        if m:
            D[i, 5] = a[1]
            D[i, 6] = w[1]
            D[i, 7] = (w[-1] - w[1]) / (m - 1) if m > 1 else 0.0
            D[i, 8] = m
            D[i, COMB_HEAD:COMB_HEAD + m] = np.cos(p[1:])
            D[i, COMB_HEAD + m:COMB_HEAD + 2 * m] = np.sin(p[1:])
        ST[i] = d.step_time if d.step_amplitude != 0.0 else math.inf
    return D, ST


def _comb_columns(db: DisturbanceBatch) -> tuple[np.ndarray, np.ndarray] | None:
    """:func:`pack_comb_disturbances` of a DisturbanceBatch: the same rows, from the
    columns at once (the same arithmetic as :func:`_comb_rows`, element by element)."""
    a, w, p = db.sin_amplitudes, db.sin_frequencies, db.sin_phases
    B, S = a.shape
    m = max(0, S - 1)
    if m:
        an, wn = a[:, 1:], w[:, 1:]
        if not np.all(an == an[:, :1]):
            return None
        if m > 2:
            dw = ((wn[:, -1] - wn[:, 0]) / (m - 1))[:, None]
            if not np.all(np.abs(np.diff(wn, axis=1) - dw) <= 1e-12 * np.abs(dw)):
                return None
    D = np.zeros((B, COMB_HEAD + 2 * m))
    D[:, 0] = db.step_amplitude
    D[:, 1] = db.step_time
    if S:
        D[:, 2], D[:, 3], D[:, 4] = a[:, 0], w[:, 0], p[:, 0]
    if m:
        D[:, 5] = a[:, 1]
        D[:, 6] = w[:, 1]
        D[:, 7] = (w[:, -1] - w[:, 1]) / (m - 1) if m > 1 else 0.0
        D[:, 8] = m
        D[:, COMB_HEAD:COMB_HEAD + m] = np.cos(p[:, 1:])
        D[:, COMB_HEAD + m:] = np.sin(p[:, 1:])
    ST = np.where(db.step_amplitude != 0.0, db.step_time, math.inf)
    return D, ST


def _reduce_unsupported(problem, method: str) -> str | None:
    """None when the study kernel of ``method`` reduces ``problem`` exactly as
    :func:`flexjoint.simulation.reduce.reduce_result` reduces its full run."""
    if method not in REDUCE_KERNELS:
        return f"{method} has no reducing kernel"
    if problem.feedforward != "none":
        return "the reducing kernels track the plan itself (feedforward='none')"
    if len(problem.trajectories) != 1 or len(problem.controllers) != 1:
        return "the reducing kernels share one plan and one controller over the batch"
    se, n = problem.save_every, problem.n_steps
    if method == "rk4-compiled" and se != 1:
        return "rk4-compiled reduces on its step grid (save_every=1)"
    if method == "rk4-zoh-compiled" and se != problem.substeps:
        return "rk4-zoh-compiled reduces at the sample instants (save_every=substeps)"
    if method == "dop853-compiled" and (problem.options.error_norm != "rms5" or n % se):
        return "dop853-compiled reduces with error_norm='rms5' on a uniform output grid"
    if pack_comb_disturbances(problem.disturbances, 1) is None:
        return "the reducing kernels take step + sine + equally spaced noise disturbances"
    return None


def _columns(params, B: int) -> np.ndarray:
    """``(B, 4)`` K, J_m, J_l, Mgl of one plant or ``B`` (objects or a JointParamsBatch)."""
    if isinstance(params, JointParamsBatch):
        return np.stack([params.K, params.J_m, params.J_l, params.Mgl], axis=1)
    rows = np.array([[p.K, p.J_m, p.J_l, p.Mgl] for p in params], dtype=float)
    return np.repeat(rows, B, axis=0) if rows.shape[0] == 1 else rows


def _run_reduced(problem, method: str):
    """Run ``problem`` (its ``runs``, or every run) on the study kernel of ``method``:
    ``(None, None, info)`` with ``info["metrics"]`` ``(B, 6)``."""
    import numba

    from flexjoint._compiled import closed_loop as K
    from flexjoint._compiled import study_kernels as sk

    B = int(np.prod(problem.batch_shape)) if problem.batch_shape else 1
    nz = problem.n_states
    y0 = np.zeros((B, 5))
    y0[:, : 4 + nz] = problem.y0.reshape(B, 4 + nz)
    plants = np.empty((B, 6))
    P = problem.plants
    mdl = problem.params
    if mdl is None:                                # one controller model per run
        plants[:, 0:4] = _columns(P, B)
        plants[:, 4:6] = _columns(problem.models, B)[:, :2]
    elif isinstance(P, JointParamsBatch):         # the columns as they are
        plants[:, 0], plants[:, 1], plants[:, 2], plants[:, 3] = P.K, P.J_m, P.J_l, P.Mgl
        plants[:, 4] = mdl.K
        plants[:, 5] = mdl.J_m
    elif len(P) == 1:
        plants[:] = pack_plant(P[0], mdl)
    else:
        plants[:, 0] = [p.K for p in P]
        plants[:, 1] = [p.J_m for p in P]
        plants[:, 2] = [p.J_l for p in P]
        plants[:, 3] = [p.Mgl for p in P]
        plants[:, 4] = mdl.K
        plants[:, 5] = mdl.J_m
    dists, step_times = pack_comb_disturbances(problem.disturbances, B)
    runs = problem.runs
    if runs is not None:
        runs = np.asarray(runs, dtype=np.int64)
        plants, dists, step_times, y0 = (np.ascontiguousarray(a[runs]) for a in
                                         (plants, dists, step_times, y0))
    nb = plants.shape[0]
    traj = problem.trajectories[0]
    refc, refs = pack_reference(traj)
    gains = pack_controller(problem.controllers[0])
    spec = problem.reduce
    t_f = float(traj.t_f) if spec.t_f is None else float(spec.t_f)
    tol = float(spec.tol)
    opts = problem.options
    bound = float(opts.max_abs_state)
    t0, t1 = float(problem.t0), float(problem.t1)
    out_m = np.empty((nb, sk.N_METRICS))
    status = np.zeros(nb, dtype=np.int64)
    t_fail = np.zeros(nb)
    n_rhs = np.zeros(nb, dtype=np.int64)
    old = numba.get_num_threads()
    if opts.n_threads is not None:
        numba.set_num_threads(max(1, min(int(opts.n_threads), K.max_threads())))
    try:
        if method == "rk4-compiled":
            sk.study_rk4_batch(plants, refc, refs, gains, dists, step_times, y0, t0,
                               problem.dt, problem.n_steps, t_f, tol, bound, out_m, status,
                               t_fail, n_rhs)
        elif method == "rk4-zoh-compiled":
            m = int(problem.substeps)
            # lockstep lanes (32 runs per vector block): equal to the scalar
            # study_kernels.study_zoh_batch within 1e-12 relative (tests/test_lanes.py)
            from flexjoint._compiled.lanes import study_zoh_batch_lanes

            study_zoh_batch_lanes(plants, refc, refs, gains, dists, step_times, y0, t0,
                                  float(problem.sample_time), m, problem.n_steps // m, t_f,
                                  tol, bound, out_m, status, t_fail, n_rhs)
        else:
            keep = problem.save_indices()
            t_eval = np.minimum(t0 + keep * problem.dt, t1)
            cand = np.stack([np.full(nb, float(traj.t_f)), step_times], axis=1)
            cand = np.where((cand > t0) & (cand < t1), cand, np.inf)
            if t0 < 0.0 < t1:                  # the plan's start (break_points)
                cand = np.concatenate([cand, np.zeros((nb, 1))], axis=1)
            cand.sort(axis=1)
            dup = np.zeros_like(cand, dtype=bool)
            dup[:, 1:] = cand[:, 1:] == cand[:, :-1]
            cand[dup] = np.inf
            cand.sort(axis=1)
            n_breaks = np.isfinite(cand).sum(axis=1).astype(np.int64)
            breaks = np.ascontiguousarray(np.where(np.isfinite(cand), cand, 0.0))
            if nb == 1:
                # one run: the scalar kernel the batch runs per row (same specialisation,
                # same numbers), without compiling the parallel batch around it
                r = sk.study_dop853(plants[0], refc, refs, gains, dists[0], step_times[0],
                                    y0[0], t0, t1, t_eval,
                                    np.ascontiguousarray(breaks[0, : n_breaks[0]]),
                                    opts.rtol, opts.atol, int(opts.max_steps), t_f, tol,
                                    bound, out_m[0], np.empty((t_eval.shape[0], y0.shape[1])))
                status[0], t_fail[0], n_rhs[0] = r[0], r[1], r[3]
            else:
                sk.study_dop853_batch(plants, refc, refs, gains, dists, step_times, y0, t0,
                                      t1, t_eval, breaks, n_breaks, opts.rtol, opts.atol,
                                      int(opts.max_steps), t_f, tol, bound, out_m, status,
                                      t_fail, n_rhs)
    finally:
        numba.set_num_threads(old)
    info = {"backend": method, "n_rhs_evaluations": int(n_rhs.sum()), "metrics": out_m,
            "status": status, "t_fail": t_fail, "reduced_in": REDUCE_KERNELS[method]}
    if method == "rk4-zoh-compiled":
        info["control"] = (f"zero-order hold, sample time {problem.sample_time:g} s "
                           f"({problem.substeps} RK4 substeps)")
    return None, None, info


for _m in COMPILED_METHODS:
    register_backend(CompiledBackend(_m))
