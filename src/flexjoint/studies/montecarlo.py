"""Monte Carlo robustness study of the closed loop (beyond the paper).

Each sample perturbs the *plant* parameters K, J_m, J_l, Mgl (relative spread, uniform or
normal) and draws a motor-side disturbance ``d(t)`` (a step of random sign, size and onset,
a sinusoid of random frequency and phase, and band-limited noise: equal-amplitude
sinusoids on a frequency band with random phases). The controllers keep the *nominal*
model in ``φ = (K/J_m)(ϑ − η) + ϑ̃''`` and ``τ = −J_m u`` (they do not know the error):
this is what makes the study a robustness test.

The study only samples, chunks and stores: each chunk is one batched
``flexjoint.simulate(plants, controller, plan, model=nominal, disturbance=[...],
reduce=Reduce(tol, t_f), on_failure="flag")`` call per controller, with the chunk's plants
and disturbances as columns (:class:`~flexjoint.models.params.JointParamsBatch`,
:class:`~flexjoint.models.disturbance.DisturbanceBatch`: no per-sample objects; item ``i``
equals :func:`perturbed_plants` / :func:`sample_disturbance` of sample ``i``).
:mod:`flexjoint.simulation` packs them and, for the compiled single joint, reduces the
metrics inside the kernel (memory ``O(chunk)``, no per-step buffer). Every
controller runs with its own ``sample_time`` (default 5e-4 s: the 2 kHz digital controller,
zero-order hold; 0 = the continuous idealisation); the integrator is the one
``simulate(solver="auto")`` picks (``integrator="rk4"``: ``"auto-fixed"``, a fixed step for
every law), recorded per controller in ``integrators`` (:func:`integrators_of`).

Metrics per sample: :data:`flexjoint.simulation.reduce.METRICS` (residual vibration, the
half peak-to-peak of ``E = η − ϑ`` after ``t_f``; convergence time of ``|e1| < tol``, ``nan``
if it does not settle; peak ``|τ_m|``; max ``|e1|``; IAE; chattering), plus ``diverged``
(the run left its envelope or its bound: its metrics are nan) and ``fallback`` (the
adaptive step collapsed and the run was re-run with the fixed step).

Randomness comes only from the seed: samples are drawn chunk by chunk through
:func:`flexjoint.studies.sampling.draw` by :func:`flexjoint.studies.runner.run_chunked` (one
generator per chunk derived from ``(seed, chunk)``), so a run is reproducible, resumable
(``out_dir`` + ``resume``) and bit-identical whatever the executor (local, process pool,
Dask) and however it was interrupted.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from flexjoint.control.base import Controller
from flexjoint.errors import (
    DoubtfulSettingWarning,
    InvalidParameterError,
    InvalidTypeError,
    check_in_range,
    check_int,
    check_positive,
    check_real,
    reject_unknown,
    suggest_keywords,
)
from flexjoint.models.disturbance import Disturbance, DisturbanceBatch
from flexjoint.models.params import JointParams, JointParamsBatch
from flexjoint.simulation.reduce import METRICS, Reduce
from flexjoint.trajectories.base import Trajectory

__all__ = [
    "MonteCarloConfig",
    "MonteCarloResult",
    "run_montecarlo",
    "sample_inputs",
    "sample_disturbance",
    "simulate_perturbed",
    "compiled_supported",
    "integrators_of",
    "MonteCarloTask",
    "perturbed_plants",
    "plant_batch",
    "disturbance_batch",
    "default_controllers",
    "default_reference",
    "PERTURBABLE",
    "CONTROLLER_NAMES",
]

PERTURBABLE = ("K", "J_m", "J_l", "Mgl")
CONTROLLER_NAMES = ("fixed-time", "finite-time")
PERCENTILES = (5, 25, 50, 75, 95, 99)
INTEGRATORS = ("auto", "rk4")
#: ``config.integrator`` -> the ``solver=`` of :func:`flexjoint.simulate`
_SOLVER = {"auto": "auto", "rk4": "auto-fixed"}


def _col(controller: str, metric: str) -> str:
    """Column name of a per-sample metric (identifiers only: ``fixed_time__residual_rad``)."""
    return f"{controller.replace('-', '_')}__{metric}"


def default_controllers() -> dict[str, Controller]:
    """The paper's two controllers with the gains of section 4.2 (T_s = 1 s) and the
    default controller model (``sample_time`` 5e-4 s: 2 kHz, zero-order hold).

    The paper's ξ = 0.55 is outside the (0, 1/e) of its own proof; the
    :class:`DoubtfulSettingWarning` this raises is silenced here on purpose (documented).
    """
    from flexjoint.control import FiniteTimeNTSMC, FixedTimeNTSMC

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        fixed = FixedTimeNTSMC()
    return {"fixed-time": fixed, "finite-time": FiniteTimeNTSMC()}


def default_reference() -> Trajectory:
    """The paper's tracked plan (eq. 58): HOTP ε6 = 4.2146e-3, t_f = 2.928 s, 5° -> 45°."""
    from flexjoint.trajectories.polynomial import HOTP

    return HOTP(4.2146e-3, 2.928, math.radians(5.0), math.radians(45.0))


@suggest_keywords
@dataclass(frozen=True)
class MonteCarloConfig:
    """Configuration of a Monte Carlo study (SI units; validated).

    Attributes
    ----------
    n_samples : int
        Number of samples (>= 1; the issue asks for >= 1,000).
    spread : float
        Relative spread of the perturbed parameters, in [0, 1): uniform on
        ``[1 − spread, 1 + spread]`` times nominal, or normal with standard deviation
        ``spread/2`` (±spread = 2σ), truncated at ±3σ.
    distribution : {"uniform", "normal"}
    perturb : tuple of str
        Which of K, J_m, J_l, Mgl are perturbed.
    step_amplitude : float
        Maximum ``|step|`` of the disturbance [N·m] (actual size U(−a, a), onset U(0, t_end)).
    sin_amplitude : float
        Sinusoid amplitude [N·m], frequency U(sin_band) Hz, random phase.
    noise_rms : float
        RMS of the band-limited noise [N·m] (``noise_components`` sinusoids evenly spaced
        in ``noise_band`` Hz, random phases).
    t_end, dt : float
        Simulated span [s] and the largest RK4 step [s] (a sampled controller: substeps
        of at most ``dt`` between its samples; the metrics are taken at the samples; the
        continuous loop: the fixed step, or the adaptive solver's output grid).
    tol : float
        Convergence tolerance on ``|e1|`` [rad].
    chunk_size : int
        Samples per chunk (part of the run's identity, see :mod:`flexjoint.studies.runner`).
    integrator : {"auto", "rk4"}
        The ``solver=`` of the study's :func:`flexjoint.simulate` calls: ``"auto"``
        (default) what ``simulate`` picks for each controller (a sampled controller, the
        default 2 kHz: ``"rk4-zoh-compiled"``; the continuous idealisation: adaptive DOP853
        for the fixed-time law with the fixed step as its fallback, RK4 for the finite-time
        law); ``"rk4"``: ``solver="auto-fixed"`` (a fixed step for every law). Recorded per
        controller in ``integrators`` (:func:`integrators_of`).
    command : {"plan", "eq18"}
        What the motor tracks: the plan itself (``"plan"``, the paper's §4.2; a flatness plan
        then carries its own gravity term) or the eq. 18 command ``ϑ̃ + (Mgl/K) sin η`` with
        the measured link angle (``"eq18"``; derivatives from the measured η̇ and the
        nominal-model η̈), which makes eq. 17 exact in the nominal plant for every planner.
    x0 : {"rest_at_zero", "on_reference"}
        Initial state: plant at rest at 0 rad (the paper's §4.2 reading, e1(0) = ϑ̃(0)) or
        motor at rest on ϑ̃(0) with the link at the perturbed static equilibrium.

    Examples
    --------
    >>> import flexjoint as fj
    >>> cfg = fj.MonteCarloConfig(n_samples=100, spread=0.2)      # ±20 %, uniform
    >>> cfg.distribution, cfg.perturb, cfg.t_end                  # t_end [s]
    ('uniform', ('K', 'J_m', 'J_l', 'Mgl'), 6.0)
    """

    n_samples: int = 1000
    spread: float = 0.2
    distribution: str = "uniform"
    perturb: tuple[str, ...] = PERTURBABLE
    step_amplitude: float = 1.0
    sin_amplitude: float = 0.5
    sin_band: tuple[float, float] = (0.2, 2.0)
    noise_rms: float = 0.2
    noise_band: tuple[float, float] = (1.0, 20.0)
    noise_components: int = 16
    t_end: float = 6.0
    dt: float = 1e-3
    tol: float = 1e-3
    chunk_size: int = 250
    x0: str = "on_reference"
    command: str = "plan"
    integrator: str = "auto"

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "n_samples", check_int("n_samples", self.n_samples, minimum=1))
        set_(self, "spread", check_in_range("spread", self.spread, 0.0, 1.0, lo_open=False,
                                            hint="pass a relative spread such as 0.2"))
        if self.distribution not in ("uniform", "normal"):
            raise InvalidParameterError(
                f"distribution must be 'uniform' or 'normal', got {self.distribution!r}"
            )
        perturb = tuple(self.perturb)
        reject_unknown(perturb, PERTURBABLE, context="perturb")
        set_(self, "perturb", perturb)
        for name in ("step_amplitude", "sin_amplitude", "noise_rms"):
            v = check_real(name, getattr(self, name))
            if v < 0:
                raise InvalidParameterError(f"{name} must be >= 0 N·m, got {v!r} N·m")
            set_(self, name, v)
        for name in ("sin_band", "noise_band"):
            lo, hi = (check_positive(f"{name}[{i}]", v, unit="Hz")
                      for i, v in enumerate(getattr(self, name)))
            if hi < lo:
                raise InvalidParameterError(f"{name} must satisfy LO <= HI, got ({lo}, {hi}) Hz")
            set_(self, name, (lo, hi))
        set_(self, "noise_components", check_int("noise_components", self.noise_components))
        set_(self, "t_end", check_positive("t_end", self.t_end, unit="s"))
        set_(self, "dt", check_in_range("dt", self.dt, 0.0, 0.01, hi_open=False, unit="s",
                                        hint="pass a step such as 1e-3 s"))
        set_(self, "tol", check_positive("tol", self.tol, unit="rad"))
        set_(self, "chunk_size", check_int("chunk_size", self.chunk_size))
        if self.command not in ("plan", "eq18"):
            raise InvalidParameterError(
                f"command must be 'plan' or 'eq18', got {self.command!r}"
            )
        if self.x0 not in ("rest_at_zero", "on_reference"):
            raise InvalidParameterError(
                f"x0 must be 'rest_at_zero' or 'on_reference', got {self.x0!r}"
            )
        if self.integrator not in INTEGRATORS:
            raise InvalidParameterError(
                f"integrator must be one of {', '.join(map(repr, INTEGRATORS))}, got "
                f"{self.integrator!r} ('auto': what simulate(solver='auto') picks per law)"
            )

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (JSON friendly; hashed into a study's identity).

        Returns
        -------
        dict
            Every field, with the unit in the key where it has one (``t_end_s``, ``dt_s``,
            ``tol_rad``, ``step_amplitude_Nm``, ``sin_band_Hz``...) and tuples as lists.

        Examples
        --------
        >>> import flexjoint as fj
        >>> d = fj.MonteCarloConfig(n_samples=4).to_dict()
        >>> d["n_samples"], d["t_end_s"], d["dt_s"]                   # [s]
        (4, 6.0, 0.001)
        """
        d = asdict(self)
        d["perturb"] = list(self.perturb)
        d["sin_band_Hz"] = list(d.pop("sin_band"))
        d["noise_band_Hz"] = list(d.pop("noise_band"))
        for k in ("step_amplitude", "sin_amplitude", "noise_rms"):
            d[f"{k}_Nm"] = d.pop(k)
        d["t_end_s"] = d.pop("t_end")
        d["dt_s"] = d.pop("dt")
        d["tol_rad"] = d.pop("tol")
        return d


# ------------------------------------------------------------------------- sampling
def sample_inputs(config: MonteCarloConfig, nominal: JointParams, rng: np.random.Generator,
                  size: int) -> dict[str, np.ndarray]:
    """Draw ``size`` samples: plant parameters and disturbance parameters (arrays).

    One :func:`flexjoint.studies.sampling.draw` block for the perturbed parameters (in the
    order K, J_m, J_l, Mgl) and the four disturbance scalars, then the noise phases
    ``(size, noise_components)``. Unperturbed parameters are nominal (no draw).
    """
    from flexjoint.studies.sampling import Uniform, draw, relative

    s = config.spread
    factor = relative(s, config.distribution) if s > 0 else None
    specs: dict = {}
    if factor is not None:
        specs.update({name: factor for name in PERTURBABLE if name in config.perturb})
    specs["step_amplitude_Nm"] = Uniform(-config.step_amplitude, config.step_amplitude)
    specs["step_time_s"] = Uniform(0.0, config.t_end)
    specs["sin_frequency_Hz"] = Uniform(*config.sin_band)
    specs["sin_phase_rad"] = Uniform(0.0, 2 * math.pi)
    d = draw(specs, rng, size)
    out: dict[str, np.ndarray] = {}
    for name in PERTURBABLE:
        nom = getattr(nominal, name)
        out[name] = nom * d[name] if name in d else np.full(size, float(nom))
    out["step_amplitude_Nm"] = d["step_amplitude_Nm"]
    out["step_time_s"] = d["step_time_s"]
    out["sin_frequency_rad_s"] = 2 * math.pi * d["sin_frequency_Hz"]
    out["sin_phase_rad"] = d["sin_phase_rad"]
    out["noise_phases_rad"] = 2 * math.pi * rng.random((size, config.noise_components))
    return out


def _noise_frequencies(config: MonteCarloConfig) -> np.ndarray:
    return 2 * math.pi * np.linspace(*config.noise_band, config.noise_components)


def sample_disturbance(config: MonteCarloConfig, inputs: dict[str, np.ndarray],
                       i: int) -> Disturbance:
    """The :class:`~flexjoint.Disturbance` of sample ``i`` (for re-simulation)."""
    m = config.noise_components
    amps = [config.sin_amplitude] + [config.noise_rms * math.sqrt(2.0 / m)] * m
    freqs = [float(inputs["sin_frequency_rad_s"][i])] + _noise_frequencies(config).tolist()
    phases = [float(inputs["sin_phase_rad"][i])] + inputs["noise_phases_rad"][i].tolist()
    return Disturbance(step_amplitude=float(inputs["step_amplitude_Nm"][i]),
                       step_time=float(inputs["step_time_s"][i]), sin_amplitudes=amps,
                       sin_frequencies=freqs, sin_phases=phases)


def disturbance_batch(config: MonteCarloConfig, inputs: dict[str, np.ndarray]
                      ) -> DisturbanceBatch:
    """Every sample's disturbance as columns (``batch[i]`` equals
    :func:`sample_disturbance` ``(config, inputs, i)``)."""
    m = config.noise_components
    size = np.asarray(inputs["step_amplitude_Nm"]).shape[0]
    amps = np.array([config.sin_amplitude] + [config.noise_rms * math.sqrt(2.0 / m)] * m)
    freqs = np.empty((size, 1 + m))
    freqs[:, 0] = inputs["sin_frequency_rad_s"]
    freqs[:, 1:] = _noise_frequencies(config)
    phases = np.empty((size, 1 + m))
    phases[:, 0] = inputs["sin_phase_rad"]
    phases[:, 1:] = inputs["noise_phases_rad"]
    return DisturbanceBatch(inputs["step_amplitude_Nm"], inputs["step_time_s"], amps, freqs,
                            phases)


# ----------------------------------------------------------------------- integration
def plant_batch(nominal: JointParams, inputs: dict[str, np.ndarray]) -> JointParamsBatch:
    """The true plant of every sample as columns (``batch[i]`` equals
    :func:`perturbed_plants` ``(nominal, inputs)[i]``)."""
    del nominal         # every column is in inputs (nominal where not perturbed)
    return JointParamsBatch(*(np.asarray(inputs[n], dtype=float).reshape(-1)
                              for n in PERTURBABLE))


def perturbed_plants(nominal: JointParams, inputs: dict[str, np.ndarray]
                     ) -> tuple[JointParams, ...]:
    """The true plant of every sample (``inputs[name][i]`` for K, J_m, J_l, Mgl)."""
    vals = {n: np.asarray(inputs[n], dtype=float).reshape(-1) for n in PERTURBABLE}
    size = vals["K"].size
    return tuple(nominal.replace(**{n: float(vals[n][i]) for n in PERTURBABLE})
                 for i in range(size))


def _plan(reference: Trajectory, config: MonteCarloConfig) -> Trajectory:
    """The tracked plan: the plan itself, or its eq. 18 compensated plan (``command="eq18"``,
    with ``feedforward="measured"``)."""
    if config.command != "eq18":
        return reference
    from flexjoint.analysis.robustness import compensated_plan

    return compensated_plan(reference)


def _simulate_kwargs(config: MonteCarloConfig, reference: Trajectory) -> dict[str, Any]:
    """The keywords of the study's :func:`flexjoint.simulate` call (but plants and
    disturbances): the span, step, initial state, command, solver and the reduction."""
    eq18 = config.command == "eq18"
    return {"t_span": (0.0, config.t_end), "dt": config.dt, "initial_condition": config.x0,
            "feedforward": "measured" if eq18 else "none",
            "solver": _SOLVER[config.integrator],
            "reduce": Reduce(METRICS, tol=config.tol, t_f=float(reference.t_f))}


def simulate_perturbed(controller: Controller, nominal: JointParams, reference: Trajectory,
                       config: MonteCarloConfig, inputs: dict[str, np.ndarray], *,
                       n_threads: int | None = None) -> dict[str, np.ndarray]:
    """The closed loop of a chunk of perturbed plants: one batched, reduced
    :func:`flexjoint.simulate` call.

    ``controller`` uses ``nominal`` in its law (``model=nominal``); plant ``i`` has
    ``inputs[name][i]`` and the disturbance :func:`sample_disturbance` ``(config, inputs,
    i)``, both passed as columns (:func:`plant_batch`, :func:`disturbance_batch`: no
    per-sample objects); the controller's own ``sample_time``;
    ``solver="auto"`` (``config.integrator="rk4"``: ``"auto-fixed"``), ``dt=config.dt``,
    ``reduce=Reduce(METRICS, tol=config.tol, t_f=plan.t_f)``, ``on_failure="flag"``.

    Returns per-sample columns: the metrics of
    :data:`~flexjoint.simulation.reduce.METRICS` (nan for a failed run), ``diverged`` and
    ``fallback`` (bool).
    """
    from flexjoint.simulation import simulate

    plants = plant_batch(nominal, inputs)
    B = len(plants)
    plan = _plan(reference, config)
    options = None if n_threads is None else {"n_threads": int(n_threads)}
    res = simulate(plants, controller, plan, model=nominal,
                   disturbance=disturbance_batch(config, inputs), on_failure="flag",
                   options=options, **_simulate_kwargs(config, plan))
    out = {k: np.asarray(v, dtype=float).reshape(B) for k, v in res.metrics.items()}
    out["diverged"] = np.asarray(res.status).reshape(B) != 0
    out["fallback"] = np.asarray(res.fallback_runs).reshape(B)
    return out


def _describe(controller: Controller, reference: Trajectory, config: MonteCarloConfig,
              nominal: JointParams | None = None, *, with_dt: bool = True) -> dict[str, Any]:
    """:func:`flexjoint.simulation.driver.describe_simulation` of the study's runs
    (``with_dt=False``: on simulate's default grid, for what does not depend on ``dt``)."""
    from flexjoint.simulation.driver import describe_simulation

    nominal = JointParams.paper() if nominal is None else nominal
    plan = _plan(reference, config)
    kw = _simulate_kwargs(config, plan)
    if not with_dt:
        kw["dt"] = None
    return describe_simulation(nominal, controller, plan, model=nominal, **kw)


def compiled_supported(controller: Controller, reference: Trajectory,
                       config: MonteCarloConfig) -> bool:
    """Whether a chunk of this study is reduced inside a compiled kernel (else the driver
    reduces the full histories of the numpy backends: slower, more memory)."""
    how = _describe(controller, reference, config, with_dt=False)
    return how["reduce"].startswith("in the kernel")


@dataclass(frozen=True)
class MonteCarloTask:
    """One chunk of a Monte Carlo study (picklable: runs on process and Dask workers).

    ``task(chunk)`` draws the chunk's inputs from ``chunk.rng`` and returns the inputs and
    ``<controller>__<metric>`` columns (:func:`simulate_perturbed` per controller).
    """

    config: MonteCarloConfig
    params: JointParams
    reference: Trajectory
    controllers: tuple[tuple[str, Controller], ...]
    n_threads: int | None = None

    def __call__(self, chunk) -> dict[str, np.ndarray]:
        inputs = sample_inputs(self.config, self.params, chunk.rng, chunk.size)
        out = dict(inputs)
        for name, ctrl in self.controllers:
            res = simulate_perturbed(ctrl, self.params, self.reference, self.config, inputs,
                                     n_threads=self.n_threads)
            for k, v in res.items():
                out[_col(name, k)] = v
        return out


# ---------------------------------------------------------------------------- driver
@dataclass(frozen=True)
class MonteCarloResult:
    """Per-sample inputs and metrics for each controller, with summaries.

    Attributes
    ----------
    config : MonteCarloConfig
    seed : int
        Root seed (every sample is a function of it).
    controllers : tuple of str
    samples : dict
        ``samples[name]`` (inputs: K, J_m, J_l, Mgl, disturbance parameters) and
        ``samples["<controller>__<metric>"]`` (``-`` replaced by ``_``, e.g.
        ``fixed_time__residual_rad``); arrays of length ``n_samples``.
    reference : dict
        Description of the tracked plan.
    run : dict or None
        The run's shape and identity hash (:meth:`ChunkedRunResult.to_dict` without
        bookkeeping, so a resumed study's summary equals an uninterrupted one's).
    chunks : dict
        ``{"computed": [...], "reused": [...]}``: which chunks this call computed and which
        it loaded (bookkeeping; not in :meth:`to_dict`).
    integrators : dict
        ``{controller: how it was integrated}`` (:func:`integrators_of`; also in the
        study identity, so a resume with other settings is refused).

    Examples
    --------
    >>> import flexjoint as fj
    >>> res = fj.run_montecarlo(fj.MonteCarloConfig(n_samples=4, chunk_size=4), seed=1)
    >>> res.controllers, res.seed, res.config.n_samples
    (('fixed-time', 'finite-time'), 1, 4)
    """

    config: MonteCarloConfig
    seed: int
    controllers: tuple[str, ...]
    samples: dict[str, np.ndarray] = field(repr=False)
    reference: dict = field(default_factory=dict)
    run: dict | None = None
    chunks: dict = field(default_factory=dict, compare=False)
    integrators: dict = field(default_factory=dict)

    def metric(self, controller: str, name: str) -> np.ndarray:
        """Per-sample values of ``name`` (one of METRICS) for ``controller``.

        Parameters
        ----------
        controller : str
            One of ``controllers`` (``"fixed-time"``, ``"finite-time"``).
        name : str
            A metric: ``residual_rad``, ``convergence_time_s``, ``peak_torque_Nm``,
            ``max_error_rad``, ``iae_rad_s`` or ``chattering_Nm`` (unit in the name).

        Returns
        -------
        numpy.ndarray
            Shape ``(n_samples,)``; ``nan`` where the sample has no value (e.g. diverged).

        Raises
        ------
        InvalidParameterError
            An unknown controller or metric (the message lists the valid ones).

        Examples
        --------
        >>> import flexjoint as fj
        >>> res = fj.run_montecarlo(fj.MonteCarloConfig(n_samples=4, chunk_size=4), seed=1)
        >>> res.metric("finite-time", "peak_torque_Nm").shape           # [N·m] per sample
        (4,)
        """
        if controller not in self.controllers:
            raise InvalidParameterError(
                f"controller must be one of {', '.join(self.controllers)}, got {controller!r}"
            )
        if name not in METRICS:
            raise InvalidParameterError(f"metric must be one of {', '.join(METRICS)}, "
                                        f"got {name!r}")
        return self.samples[_col(controller, name)]

    def summary(self) -> dict[str, dict[str, dict[str, float | None]]]:
        """``{controller: {metric: {mean, std, min, p5..p99, max, n_valid}}}`` (nan -> None).

        Returns
        -------
        dict
            Per controller: one statistics dict per metric over its finite values (units
            of the metric; only ``n_valid`` when none is finite), plus
            ``{"diverged": {"count": ...}, "fallback": {"count": ...}}``.

        Examples
        --------
        >>> import flexjoint as fj
        >>> res = fj.run_montecarlo(fj.MonteCarloConfig(n_samples=4, chunk_size=4), seed=1)
        >>> row = res.summary()["fixed-time"]["residual_rad"]         # [rad]
        >>> row["n_valid"], sorted(row)
        (4, ['max', 'mean', 'min', 'n_valid', 'p25', 'p5', 'p50', 'p75', 'p95', 'p99', 'std'])
        >>> res.summary()["fixed-time"]["diverged"]
        {'count': 0}
        """
        out: dict[str, dict[str, dict[str, float | None]]] = {}
        for c in self.controllers:
            out[c] = {}
            for mname in METRICS:
                v = self.metric(c, mname)
                ok = v[np.isfinite(v)]
                row: dict[str, float | None] = {"n_valid": int(ok.size)}
                if ok.size:
                    row.update(mean=float(ok.mean()), std=float(ok.std()), min=float(ok.min()),
                               max=float(ok.max()))
                    for p in PERCENTILES:
                        row[f"p{p}"] = float(np.percentile(ok, p))
                out[c][mname] = row
            out[c]["diverged"] = {"count": int(np.sum(self.samples[_col(c, "diverged")]))}
            fb = self.samples.get(_col(c, "fallback"))
            out[c]["fallback"] = {"count": 0 if fb is None else int(np.sum(fb))}
        return out

    def histograms(self, bins: int = 30) -> dict[str, dict[str, dict[str, list[float]]]]:
        """Histogram data ``{controller: {metric: {edges, counts}}}`` (``bins`` equal bins
        over each controller's own range of finite values; empty metrics are omitted).

        Parameters
        ----------
        bins : int
            Number of equal-width bins per histogram.

        Returns
        -------
        dict
            ``edges`` (``bins + 1`` values, units of the metric) and ``counts`` (``bins``
            integers) per controller and metric.

        Examples
        --------
        >>> import flexjoint as fj
        >>> res = fj.run_montecarlo(fj.MonteCarloConfig(n_samples=4, chunk_size=4), seed=1)
        >>> h = res.histograms(bins=5)["fixed-time"]["residual_rad"]
        >>> len(h["edges"]), sum(h["counts"])
        (6, 4)
        """
        bins = check_int("bins", bins)
        out: dict[str, dict[str, dict[str, list[float]]]] = {c: {} for c in self.controllers}
        for c in self.controllers:
            for mname in METRICS:
                v = self.metric(c, mname)
                v = v[np.isfinite(v)]
                if v.size == 0:
                    continue
                lo, hi = float(v.min()), float(v.max())
                if hi <= lo:
                    hi = lo + max(abs(lo), 1.0) * 1e-9
                counts, edges = np.histogram(v, bins=bins, range=(lo, hi))
                out[c][mname] = {"edges": edges.tolist(), "counts": counts.tolist()}
        return out

    def to_dict(self, *, samples: bool = False) -> dict[str, Any]:
        """Plain-data form of the study (JSON friendly; what ``study.json`` holds).

        Parameters
        ----------
        samples : bool
            Also include every per-sample input and metric (``samples``: lists of length
            ``n_samples``, ``nan`` for missing values).

        Returns
        -------
        dict
            ``config``, ``seed``, ``controllers``, ``reference``, ``summary``,
            ``histograms``, ``run``, ``integrators`` (and ``samples``).

        Examples
        --------
        >>> import flexjoint as fj
        >>> res = fj.run_montecarlo(fj.MonteCarloConfig(n_samples=4, chunk_size=4), seed=1)
        >>> sorted(res.to_dict())
        ['config', 'controllers', 'histograms', 'integrators', 'reference', 'run', 'seed',
         'summary']
        >>> len(res.to_dict(samples=True)["samples"]["K"])                # one per sample
        4
        """
        d: dict[str, Any] = {"config": self.config.to_dict(), "seed": self.seed,
                             "controllers": list(self.controllers),
                             "reference": self.reference, "summary": self.summary(),
                             "histograms": self.histograms(), "run": self.run,
                             "integrators": self.integrators}
        if samples:
            d["samples"] = {k: np.where(np.isfinite(v), v, np.nan).tolist()
                            if v.dtype.kind == "f" else v.tolist()
                            for k, v in self.samples.items()}
        return d


def montecarlo_meta(config: MonteCarloConfig, params: JointParams, reference: Trajectory,
                    controllers: dict[str, Controller]) -> dict[str, Any]:
    """Everything that determines a study's numbers (hashed into its identity)."""
    return {"config": config.to_dict(), "params": params.to_dict(),
            "reference": reference_description(reference),
            "controllers": {k: c.to_dict() for k, c in controllers.items()},
            "integrators": integrators_of(config, reference, controllers, params),
            "sampler": "flexjoint.studies.sampling.draw/1"}


def integrators_of(config: MonteCarloConfig, reference: Trajectory,
                   controllers: dict[str, Controller], params: JointParams | None = None
                   ) -> dict[str, dict[str, Any]]:
    """How each controller's runs are integrated and reduced (the backend ``simulate``
    picks, its step, the controller's ``sample_time_s``, in-kernel or driver reduction,
    the auto fallback): :func:`flexjoint.simulation.driver.describe_simulation`."""
    return {name: _describe(ctrl, reference, config, params)
            for name, ctrl in controllers.items()}


def reference_description(reference: Trajectory) -> dict[str, Any]:
    return {"type": type(reference).__name__, "t_f_s": reference.t_f,
            "start_rad": reference.start, "end_rad": reference.end, "repr": repr(reference)}


def metric_columns(controllers) -> list[str]:
    """The per-sample metric columns of a study (what the summary needs)."""
    return [_col(c, m) for c in controllers for m in (*METRICS, "diverged", "fallback")]


def run_montecarlo(config: MonteCarloConfig | None = None, *, params: JointParams | None = None,
                   reference: Trajectory | None = None,
                   controllers: dict[str, Controller] | None = None, seed: int = 0,
                   out_dir=None, resume: bool = False,
                   progress: Callable[[int, int], None] | None = None,
                   executor=None, store=None, keep_inputs: bool = True,
                   n_threads: int | None = None) -> MonteCarloResult:
    """Run the Monte Carlo study.

    Parameters
    ----------
    config : MonteCarloConfig, optional
        Defaults: 1,000 samples, ±20 % uniform on K, J_m, J_l, Mgl, default disturbances.
    params : JointParams, optional
        Nominal parameters (default :meth:`JointParams.paper`), also the controllers' model.
    reference : Trajectory, optional
        Motor plan tracked (default: eq. 58, see :func:`default_reference`).
    controllers : dict name -> Controller, optional
        Default: both controllers of the paper (:func:`default_controllers`). Each runs
        with its own ``sample_time`` (``integrators[name]["sample_time_s"]`` records it).
    seed : int
        Root seed (>= 0). The same seed gives bit-identical samples and metrics, whatever
        the executor.
    out_dir : path, optional
        Claim this folder and keep the finished chunks there
        (:func:`flexjoint.studies.runner.run_chunked`); with ``resume`` continue an
        interrupted run. Without it (and without ``store``), nothing is written.
    progress : callable, optional
        ``progress(done, total)`` in samples (the CLI passes a tqdm bar).
    executor : concurrent.futures.Executor, optional
        Where the chunks run (default: this process); e.g. a Dask client's
        ``get_executor()`` (:mod:`flexjoint.studies.executors`).
    store : flexjoint.studies.store.ChunkStore, optional
        An opened store (the CLI's owned folder) instead of ``out_dir``; its identity must
        be :func:`flexjoint.studies.runner.run_identity` of this study.
    keep_inputs : bool
        Keep the sampled inputs in ``result.samples`` (default). False keeps only the
        metric columns (8 bytes per metric, controller and sample; the inputs stay in the
        chunk files): what bounds a large study's memory.
    n_threads : int, optional
        Threads of the compiled kernel per chunk (default: numba's, all cores). Does not
        change the numbers.

    Returns
    -------
    MonteCarloResult
        Per-run metrics per controller (:meth:`MonteCarloResult.metric`), their summary
        statistics, the samples (``keep_inputs``), the seed and the integrators used.

    Raises
    ------
    InvalidParameterError
        A negative seed, an invalid config or controller set, or an ``out_dir`` that holds
        a study of other inputs.

    Examples
    --------
    >>> import flexjoint as fj
    >>> res = fj.run_montecarlo(fj.MonteCarloConfig(n_samples=4, chunk_size=4), seed=1)
    >>> sorted(res.summary())                       # both controllers of the paper
    ['finite-time', 'fixed-time']
    >>> res.metric("fixed-time", "residual_rad").shape   # one value per sample [rad]
    (4,)
    """
    from flexjoint.studies.runner import run_chunked

    config = MonteCarloConfig() if config is None else config
    if not isinstance(config, MonteCarloConfig):
        raise InvalidTypeError(f"config must be a MonteCarloConfig, got {type(config).__name__}")
    params = JointParams.paper() if params is None else params
    if not isinstance(params, JointParams):
        raise InvalidTypeError(f"params must be a JointParams, got {type(params).__name__}")
    reference = default_reference() if reference is None else reference
    if not isinstance(reference, Trajectory):
        raise InvalidTypeError(f"reference must be a Trajectory, got {type(reference).__name__}")
    if reference.t_f >= config.t_end:
        raise InvalidParameterError(
            f"t_end={config.t_end!r} s must exceed the plan duration {reference.t_f!r} s to "
            "measure residual vibration; increase t_end"
        )
    controllers = default_controllers() if controllers is None else dict(controllers)
    if not controllers or not all(isinstance(c, Controller) for c in controllers.values()):
        raise InvalidTypeError("controllers must be a non-empty dict of name -> Controller")
    seed = check_int("seed", seed, minimum=0)
    if not isinstance(keep_inputs, bool):
        raise InvalidTypeError(f"keep_inputs must be True or False, got {keep_inputs!r}")
    names = tuple(controllers)
    task = MonteCarloTask(config, params, reference, tuple(controllers.items()), n_threads)
    meta = montecarlo_meta(config, params, reference, controllers)
    run = run_chunked(task, config.n_samples, chunk_size=config.chunk_size, seed=seed,
                      out_dir=out_dir, store=store, resume=resume, progress=progress,
                      meta=meta, executor=executor, command="montecarlo",
                      keep=None if keep_inputs else metric_columns(names))
    return MonteCarloResult(config=config, seed=seed, controllers=names, samples=run.data,
                            reference=reference_description(reference),
                            run=run.to_dict(bookkeeping=False),
                            chunks={"computed": list(run.computed),
                                    "reused": list(run.reused)},
                            integrators=meta["integrators"])
