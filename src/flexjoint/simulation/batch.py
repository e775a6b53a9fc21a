"""Many closed-loop runs at once on compiled kernels (numba), in parallel over runs.

Public API
----------
:func:`simulate_batch`
    ``B`` independent closed-loop runs (plant parameters, controller, reference, initial
    error and disturbance may differ per run) on the compiled kernels of
    :mod:`flexjoint._compiled.closed_loop`, spread over threads (``numba.prange`` over runs).
    Each run
    executes exactly the scalar code of a single run, so run ``i`` of a batch equals the same
    run done alone (tested to <= 1e-10; in practice bit for bit).
:func:`flexjoint.studies.sampling.sample_parameters`
    Seeded sampling of perturbed plants (K, J_l, J_m, Mgl each uniformly within
    ``±spread`` of nominal) and initial tracking errors ``e1(0)`` (uniform in a range),
    returning a :class:`ParameterSample` to pass to :func:`simulate_batch`. Defined in
    :mod:`flexjoint.studies.sampling` (the one sampler of the studies; not re-exported
    here: simulation/ imports nothing above it).
:class:`BatchResult`
    Time-first arrays ``(N, B)`` like :class:`flexjoint.SimulationResult`, so every
    function of :mod:`flexjoint.analysis.metrics` applies to the whole batch at once;
    ``result[i]`` is run ``i`` as a ``SimulationResult``.

It also registers two backends of :func:`flexjoint.simulation.driver`:

``method="rk4-compiled"``
    The same fixed-step RK4 as ``"rk4"`` (same grid, same stage times, control law evaluated
    at every stage), compiled: equal to ``"rk4"`` to rounding (<= 1e-10 tested).
``method="rk4-zoh-compiled"``
    The sampled (digital) controller of ``"rk4-zoh"`` (law evaluated once per step and held,
    RK4 on the plant), compiled: equal to ``"rk4-zoh"`` (tested).
``method="dopri-compiled"``
    Adaptive Dormand-Prince 5(4) with ``rtol``/``atol`` (mixed RMS norm, as scipy), dense
    output on the ``dt`` grid, exact steps onto ``t_f`` and onto a disturbance step. The fast
    choice for the fixed-time NTSMC (accuracy reference: ``"scipy"``); do not use it for the
    finite-time NTSMC (non-Lipschitz: the step size collapses; use ``"rk4-compiled"``).
``method="dop853-compiled"``
    Adaptive Dormand-Prince 8(5,3) (Hairer's DOP853 coefficients and error norm, as scipy) with
    PI step-size control, 7th-order dense output, same break-point handling. ~25 % faster
    than ``"dopri-compiled"`` on the nominal fixed-time run, but its error control can fail
    when a step straddles a zero crossing of the sliding variable (``sig(s)^0.9`` is not
    Lipschitz there): an ``e1`` error of 2.9e-8 on 1 of 100 sampled plants at rtol 1e-9. Prefer
    ``"dopri-compiled"`` (robust: error proportional to rtol on every plant tested).

Both support :class:`~flexjoint.trajectories.PolynomialTrajectory` references (HOTP, quintic,
cubic) and the two NTSMC controllers of :mod:`flexjoint.control`; other references or
controllers raise :class:`~flexjoint.errors.InvalidParameterError` naming the numpy backend
to use instead.

Example (the Monte Carlo of issue 5)::

    from flexjoint import FixedTimeNTSMC, HOTP, JointParams
    from flexjoint.simulation.batch import simulate_batch
    from flexjoint.studies.sampling import sample_parameters
    sample = sample_parameters(1000, spread=0.2, e1_0_range=(0.0, np.radians(15)), rng=1)
    ref = HOTP(4.2146e-3, 2.928, np.radians(15), np.radians(45))
    res = simulate_batch(sample, FixedTimeNTSMC(), ref, e1_0=sample.e1_0)
    res.e1.shape   # (N, 1000);  flexjoint.analysis.metrics.residual_vibration(res.t, res.E, 2.928)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flexjoint.control.base import Controller
from flexjoint.errors import (
    InvalidParameterError,
    check_array,
    check_bounds,
    check_int,
    check_positive,
)
from flexjoint.models.disturbance import Disturbance
from flexjoint.models.params import JointParams
from flexjoint.models.plant import FlexibleJoint
from flexjoint.simulation.backends.compiled import (
    _FIXED_STEP,
    _NO_DISTURBANCE,
    COMPILED_METHODS,
    failure_error,
    pack_controller,
    pack_reference,
    pack_runs,
    run_packed,
)
from flexjoint.simulation.problem import _as_batch
from flexjoint.trajectories.base import Trajectory
from flexjoint.trajectories.polynomial import PolynomialTrajectory

__all__ = ["simulate_batch", "BatchResult", "ParameterSample"]

# ---------------------------------------------------------------------------------------------
# parameter sampling
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ParameterSample:
    """Perturbed plants and initial tracking errors drawn by :func:`sample_parameters`.

    Attributes
    ----------
    params : tuple of JointParams
        One plant per run.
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


# ---------------------------------------------------------------------------------------------
# the batch driver
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class BatchResult:
    """Time histories of ``B`` runs; arrays are time-first ``(N, B, ...)`` (as SimulationResult).

    Attributes
    ----------
    t : ndarray (N,)
        Output times [s].
    x : ndarray (N, B, 4)
        Plant states (η, η̇, ϑ, ϑ̇) [rad, rad/s].
    z : ndarray (N, B, n_states)
        Controller internal states.
    u, tau : ndarray (N, B)
        Control input ``u = −τ_m/Ĵ_m`` [rad/s²] and motor torque τ_m [N·m].
    s : ndarray (N, B)
        Sliding variable [rad/s].
    e1, e2 : ndarray (N, B)
        Tracking error ϑ̃ − ϑ [rad] and its rate [rad/s].
    E : ndarray (N, B)
        Residual vibration η − ϑ [rad] (eq. 4).
    status : ndarray (B,) int
        0 = ok, else a :data:`flexjoint.simulation.Status` code (arrays are NaN from
        the failure on, only with ``on_failure="flag"``).
    n_rhs : ndarray (B,) int
        Right-hand-side evaluations per run.
    metadata : dict
    """

    t: np.ndarray
    x: np.ndarray
    z: np.ndarray
    u: np.ndarray
    tau: np.ndarray
    s: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    E: np.ndarray
    status: np.ndarray
    n_rhs: np.ndarray
    metadata: dict[str, Any] = field(default_factory=dict)
    _inputs: dict[str, Any] = field(default_factory=dict, repr=False)

    def __len__(self) -> int:
        return int(self.status.size)

    @property
    def ok(self) -> np.ndarray:
        """Boolean mask of successful runs (B,)."""
        return self.status == 0

    def __getitem__(self, index: int):
        """Run ``index`` as a :class:`flexjoint.simulation.driver.SimulationResult`."""
        from flexjoint.simulation.result import SimulationResult

        B = len(self)
        if not isinstance(index, (int, np.integer)) or not -B <= index < B:
            raise InvalidParameterError(f"batch index must be an int in [-{B}, {B}), got {index!r}")
        i = int(index) % B
        inp = self._inputs

        def pick(seq):
            return seq[i] if len(seq) > 1 else seq[0]

        params = pick(inp["plants"])
        model = pick(inp["models"])
        tr = pick(inp["trajectories"])
        ctrl = pick(inp["controllers"])
        dist = pick(inp["disturbances"])
        ref = tr.evaluate(self.t, order=2)
        if inp["gravity_compensation"]:
            ref = FlexibleJoint(model).static_motor_reference(ref)
        md = dict(self.metadata)
        md.update({"params": params.to_dict(), "controller_params": model.to_dict(),
                   "controller": ctrl.to_dict(), "batch_index": i,
                   "disturbance": dist.to_dict()})
        md.pop("runs", None)
        return SimulationResult(
            t=self.t, x=self.x[:, i].copy(), z=self.z[:, i].copy(), u=self.u[:, i].copy(),
            tau=self.tau[:, i].copy(), s=self.s[:, i].copy(), e1=self.e1[:, i].copy(),
            e2=self.e2[:, i].copy(), E=self.E[:, i].copy(), reference=ref,
            disturbance=np.asarray(dist(self.t), float), metadata=md)

    def to_dict(self, *, arrays: bool = False) -> dict[str, Any]:
        """JSON-friendly dict (metadata and status; ``arrays=True`` adds the histories)."""
        d: dict[str, Any] = {"metadata": self.metadata, "status": self.status.tolist(),
                             "n_rhs": self.n_rhs.tolist()}
        if arrays:
            d.update({"t_s": self.t.tolist(), "x": self.x.tolist(), "z": self.z.tolist(),
                      "u_rad_per_s2": self.u.tolist(), "tau_Nm": self.tau.tolist(),
                      "s_rad_per_s": self.s.tolist(), "e1_rad": self.e1.tolist(),
                      "e2_rad_per_s": self.e2.tolist(), "E_rad": self.E.tolist()})
        return d


def _as_tuple(name: str, value, cls, hint: str) -> tuple:
    """One object or a non-empty sequence of them, as a tuple (simulate's validator)."""
    return _as_batch(name, value, cls, hint)[0]


def simulate_batch(params, controller, reference, *, e1_0=None, x0=None, t_span=(0.0, 5.0),
                   method: str = "dopri-compiled", dt: float = 1e-3, t_eval=None,
                   save_every: int = 1, rtol: float = 1e-10, atol: float = 1e-12,
                   disturbance=None, model=None, feedforward: str = "none",
                   controller_params=None, gravity_compensation: bool | None = None,
                   max_abs_state: float = 1e6,
                   max_steps: int = 1_000_000, n_threads: int | None = None,
                   on_failure: str = "raise", error_norm: str = "hairer") -> BatchResult:
    """Run ``B`` closed-loop simulations on the compiled kernels, in parallel over runs.

    Every per-run argument may be one object (shared) or a sequence of ``B`` objects; ``B``
    is the common length (length-1 sequences broadcast).

    Parameters
    ----------
    params : JointParams, sequence of JointParams, or ParameterSample
        True plant of each run. A :class:`ParameterSample` also supplies ``e1_0`` unless
        ``e1_0``/``x0`` is given.
    controller : FixedTimeNTSMC / FiniteTimeNTSMC or a sequence of them
    reference : PolynomialTrajectory or a sequence of them
        Motor plan ϑ̃ (HOTP of eq. 58 for the paper).
    e1_0 : array_like (B,), optional
        Initial tracking error [rad]: plant at rest with ``η = ϑ = ϑ̃(t0) − e1_0``
        (``e1_0 = ϑ̃(0)`` is the paper's "at rest at 0 rad"). Mutually exclusive with ``x0``.
    x0 : array_like (4,) or (B, 4), optional
        Explicit initial plant state; default (neither given): at rest at 0 rad.
    t_span : (float, float)
        Start and end time [s].
    method : {"dopri-compiled", "dop853-compiled", "rk4-compiled", "rk4-zoh-compiled"}
        Adaptive Dormand-Prince 5(4) or 8(5,3) (fixed-time NTSMC), fixed-step RK4 with
        step ``dt`` (finite-time NTSMC, or any loop with a non-Lipschitz law), or RK4 with a
        sampled controller held over each step (zero-order hold, period ``dt``).
    dt : float
        RK4 step [s] (adjusted down to divide the span, as :func:`flexjoint.simulation.driver`), and
        the output spacing of the adaptive methods when ``t_eval`` is not given.
    t_eval : array_like, optional
        Output times (adaptive methods only), ascending within ``t_span``.
    save_every : int
        Keep every ``save_every``-th RK4 step (the last one always).
    rtol, atol : float
        Tolerances of the adaptive methods (mixed RMS norm, as scipy).
    disturbance : Disturbance or sequence of Disturbance, optional
        Motor-side torque d(t) [N·m], unknown to the controller.
    model : JointParams or sequence, optional
        The controller's model (as in :func:`flexjoint.simulate`); ``controller_params`` is
        its old name (deprecated).
    feedforward : {"none", "static"}
        ``"static"``: track the eq. 18 command of the plan (``gravity_compensation=True``,
        the old spelling, deprecated).
    controller_params : JointParams or sequence, optional
        The controller's model (``φ``, ``τ = −Ĵ_m u``); default: each run's own plant.
        Pass the nominal plant for a robustness (model-mismatch) study.
    gravity_compensation : bool
        Track ``ϑ̃ + (Mgl/K) sin ϑ̃`` (eq. 18, with the controller model's Mgl/K).
    max_abs_state : float
        Divergence bound on every state [rad, rad/s].
    max_steps : int
        Attempted-step budget of the adaptive solver per run.
    n_threads : int, optional
        Threads for the batch (default: numba's, i.e. all cores).
    on_failure : {"raise", "flag"}
        Raise :class:`~flexjoint.errors.SimulationDivergedError` for the first failed run, or
        keep going and report failures in ``result.status`` (NaN arrays from the failure on).
    error_norm : {"hairer", "rms5"}
        Error estimate of ``"dop853-compiled"`` (as ``simulate(options={"error_norm": ...})``;
        ``"rms5"`` is what ``simulate(solver="auto")`` uses for the fixed-time law).

    Returns
    -------
    BatchResult

    Notes
    -----
    Memory: the outputs take ``B × N × 9 × 8`` bytes (``N`` output times), e.g. 36 MB for
    1000 runs on 501 times; split larger studies into chunks (:mod:`flexjoint.studies.runner`).
    """
    import warnings

    if controller_params is not None:
        warnings.warn("simulate_batch(controller_params=...) is deprecated; use model=",
                      DeprecationWarning, stacklevel=2)
        if model is not None:
            raise InvalidParameterError("give model= only (controller_params= is its old name)")
        model = controller_params
    controller_params = model
    if gravity_compensation is not None:
        warnings.warn("simulate_batch(gravity_compensation=...) is deprecated; use "
                      "feedforward='static' | 'none'", DeprecationWarning, stacklevel=2)
        feedforward = "static" if gravity_compensation is True else feedforward
        if not isinstance(gravity_compensation, (bool, np.bool_)):
            raise InvalidParameterError(
                f"gravity_compensation must be True or False, got {gravity_compensation!r}")
    if feedforward not in ("none", "static"):
        raise InvalidParameterError(
            f"feedforward must be 'none' or 'static' for the compiled batch, got "
            f"{feedforward!r}; feedforward='measured' needs simulate(..., solver='rk4')")
    gravity_compensation = feedforward == "static"
    if method not in COMPILED_METHODS:
        raise InvalidParameterError(
            f"method must be one of {', '.join(map(repr, COMPILED_METHODS))}, got {method!r}"
        )
    if on_failure not in ("raise", "flag"):
        raise InvalidParameterError(
            f"on_failure must be 'raise' or 'flag', got {on_failure!r}"
        )
    if error_norm not in ("hairer", "rms5"):
        raise InvalidParameterError(
            f"error_norm must be 'hairer' or 'rms5', got {error_norm!r}")
    sample = None
    if isinstance(params, ParameterSample):
        sample = params
        plants = params.params
        if e1_0 is None and x0 is None:
            e1_0 = params.e1_0
    else:
        plants = _as_tuple("params", params, JointParams, "use JointParams.paper()")
    ctrls = _as_tuple("controller", controller, Controller, "use FixedTimeNTSMC()")
    for c in ctrls:
        pack_controller(c)                  # rejects unsupported controllers by name
    trajs = _as_tuple("reference", reference, Trajectory,
                      "use e.g. HOTP(4.2146e-3, 2.928, start, end)")
    for tr in trajs:
        if not isinstance(tr, PolynomialTrajectory):
            pack_reference(tr)              # raises, naming the numpy backend
    dists = ((_NO_DISTURBANCE,) if disturbance is None else
             _as_tuple("disturbance", disturbance, Disturbance, "use Disturbance.step(1.0)"))
    models = plants if controller_params is None else _as_tuple(
        "controller_params", controller_params, JointParams, "use JointParams.paper()")
    t0, t1 = check_bounds("t_span", t_span, unit="s")
    dt = check_positive("dt", dt, unit="s")
    if dt > t1 - t0:
        raise InvalidParameterError(
            f"dt must be <= the span t_span[1] - t_span[0] = {t1 - t0!r} s, got {dt!r} s"
        )
    save_every = check_int("save_every", save_every, minimum=1)
    rtol = check_positive("rtol", rtol)
    atol = check_positive("atol", atol)
    max_abs_state = check_positive("max_abs_state", max_abs_state)
    max_steps = check_int("max_steps", max_steps, minimum=1)
    if n_threads is not None:
        n_threads = check_int("n_threads", n_threads, minimum=1)
    if e1_0 is not None and x0 is not None:
        raise InvalidParameterError(
            "give either e1_0 (initial tracking error, plant at rest) or x0 (explicit state), "
            "not both"
        )
    sizes = [len(s) for s in (plants, ctrls, trajs, dists, models)]
    e1_arr = None
    x0_arr = None
    if e1_0 is not None:
        e1_arr = np.atleast_1d(check_array("e1_0", e1_0))
        if e1_arr.ndim != 1:
            raise InvalidParameterError(f"e1_0 must be 1-D (B,), got shape {e1_arr.shape}")
        sizes.append(e1_arr.size)
    if x0 is not None:
        x0_arr = check_array("x0", x0, shape_last=4)
        if x0_arr.ndim > 2:
            raise InvalidParameterError(f"x0 must have shape (4,) or (B, 4), got {x0_arr.shape}")
        if x0_arr.ndim == 2:
            sizes.append(x0_arr.shape[0])
    B = max(sizes)
    for nm, n_ in zip(("params", "controller", "reference", "disturbance",
                       "controller_params", "e1_0/x0", "e1_0/x0"), sizes, strict=False):
        if n_ not in (1, B):
            raise InvalidParameterError(
                f"batch sizes disagree: {nm} has {n_} entries but the batch has {B}; give "
                "sequences of equal length (or length 1)"
            )
    # initial states
    nz = ctrls[0].n_states
    if any(c.n_states != nz for c in ctrls):
        raise InvalidParameterError(
            "all controllers of one batch must have the same number of internal states; "
            "batch fixed-time and finite-time runs separately"
        )
    y0 = np.zeros((B, 4 + nz))
    if e1_arr is not None:
        r0 = np.array([tr.evaluate(np.array([t0]), order=0)[0, 0] for tr in trajs])
        if gravity_compensation:
            r0 = FlexibleJoint(list(models)).static_motor_angle(r0.reshape(-1, 1))[:, 0]
        th = np.broadcast_to(r0, (B,)) - np.broadcast_to(e1_arr, (B,))
        y0[:, 0] = th
        y0[:, 2] = th
    elif x0_arr is not None:
        y0[:, :4] = np.broadcast_to(x0_arr, (B, 4))
    # time grid
    n_steps = int(math.ceil((t1 - t0) / dt - 1e-9))
    dt_eff = (t1 - t0) / n_steps
    keep = None
    if method in _FIXED_STEP:
        if t_eval is not None:
            raise InvalidParameterError(
                "t_eval is only for the adaptive methods; the fixed-step ones save every "
                "save_every-th step of dt"
            )
        keep = np.arange(0, n_steps + 1, save_every, dtype=np.int64)
        if keep[-1] != n_steps:
            keep = np.append(keep, n_steps)
        te = t0 + keep * dt_eff
    elif t_eval is None:
        keep_idx = np.arange(0, n_steps + 1, save_every)
        if keep_idx[-1] != n_steps:
            keep_idx = np.append(keep_idx, n_steps)
        te = t0 + keep_idx * dt_eff
    else:
        te = check_array("t_eval", t_eval, ndim=1)
        if te.size == 0 or np.any(np.diff(te) <= 0) or te[0] < t0 or te[-1] > t1:
            raise InvalidParameterError(
                f"t_eval must be non-empty, strictly increasing and inside t_span "
                f"[{t0!r}, {t1!r}] s"
            )
    pk = pack_runs(plants, models, trajs, ctrls, dists, y0, t0, t1, bool(gravity_compensation))
    out_y, aux, status, t_fail, qty, n_rhs = run_packed(
        pk, method=method, t0=t0, t1=t1, dt=dt_eff, n_steps=n_steps, keep=keep, t_eval=te,
        rtol=rtol, atol=atol, max_abs_state=max_abs_state, max_steps=max_steps,
        n_threads=n_threads, error_norm=error_norm)
    bad = np.flatnonzero(status != 0)
    if bad.size and on_failure == "raise":
        i = int(bad[0])
        raise failure_error(method, status[i], t_fail[i], qty[i], i, dt_eff, rtol)
    for i in bad:                              # NaN from the failure on
        late = te >= t_fail[i]
        out_y[i, late] = np.nan
        aux[i, late] = np.nan
    x = out_y[:, :, :4].transpose(1, 0, 2)
    z = out_y[:, :, 4: 4 + nz].transpose(1, 0, 2)
    tau = aux[:, :, 0].T
    jm_hat = pk.plants[:, 5]
    md: dict[str, Any] = {
        "integrator": method, "n_runs": B, "t_span_s": [t0, t1], "rtol": rtol, "atol": atol,
        "dt_s": dt_eff, "save_every": save_every, "max_abs_state": max_abs_state,
        "gravity_compensation": bool(gravity_compensation),
        "controller_model": "own plant" if controller_params is None else "given",
        "initial_condition": ("e1_0" if e1_arr is not None else
                              "explicit" if x0_arr is not None else "rest_at_zero"),
        "n_failed": int(bad.size),
    }
    if method == "dop853-compiled":
        md["error_norm"] = error_norm
    if sample is not None:
        md["sample"] = {"seed": sample.seed, "spread": sample.spread,
                        "e1_0_range_rad": list(sample.e1_0_range_rad),
                        "nominal": sample.nominal.to_dict()}
    inputs = {"plants": plants, "models": models, "trajectories": trajs, "controllers": ctrls,
              "disturbances": dists, "gravity_compensation": bool(gravity_compensation)}
    return BatchResult(
        t=np.asarray(te, float), x=x, z=z, u=-tau / jm_hat, tau=tau, s=aux[:, :, 1].T,
        e1=aux[:, :, 2].T, e2=aux[:, :, 3].T, E=x[..., 0] - x[..., 2], status=status,
        n_rhs=n_rhs, metadata=md, _inputs=inputs)
