"""Monte Carlo robustness study of the closed loop (beyond the paper).

Each sample perturbs the *plant* parameters K, J_m, J_l, Mgl (relative spread, uniform or
normal) and draws a motor-side disturbance ``d(t)`` (a step of random sign, size and onset,
a sinusoid of random frequency and phase, and band-limited noise: equal-amplitude
sinusoids on a frequency band with random phases). The controllers keep the *nominal*
model in ``φ = (K/J_m)(ϑ − η) + ϑ̃''`` and ``τ = −J_m u`` (they do not know the error):
this is what makes the study a robustness test. There is no integrator here: each chunk of
samples is one batched :func:`flexjoint.simulate` call (``plant=`` the perturbed plants,
``params=`` the nominal model, one disturbance per sample, ``on_failure="flag"``), which
runs the compiled RK4 for polynomial plans and the numpy RK4 (same scheme, equal to
rounding) for flatness/shaped plans and the eq. 18 command
(``feedforward="measured"``).

Metrics per sample (:mod:`flexjoint.analysis.metrics`): residual vibration = oscillation amplitude
of ``E = η − ϑ`` after ``t_f`` (half peak-to-peak, eq. 4), convergence time of
``|e1| < tol`` (``nan`` if the error does not settle before the end), peak ``|τ_m|``.

Randomness comes only from the seed: samples are generated chunk by chunk by
:func:`flexjoint.studies.runner.run_chunked` (one generator per chunk derived from
``(seed, chunk)``),
so a run is reproducible, resumable (``out_dir`` + ``resume``) and independent of how it
was interrupted.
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
from flexjoint.models.disturbance import Disturbance
from flexjoint.models.params import JointParams
from flexjoint.trajectories.base import Trajectory

__all__ = [
    "MonteCarloConfig",
    "MonteCarloResult",
    "run_montecarlo",
    "sample_inputs",
    "sample_disturbance",
    "simulate_perturbed",
    "perturbed_plants",
    "default_controllers",
    "default_reference",
    "PERTURBABLE",
    "CONTROLLER_NAMES",
]

PERTURBABLE = ("K", "J_m", "J_l", "Mgl")
CONTROLLER_NAMES = ("fixed-time", "finite-time")
METRICS = ("residual_rad", "convergence_time_s", "peak_torque_Nm", "max_error_rad")
PERCENTILES = (5, 25, 50, 75, 95, 99)


def _col(controller: str, metric: str) -> str:
    """Column name of a per-sample metric (identifiers only: ``fixed_time__residual_rad``)."""
    return f"{controller.replace('-', '_')}__{metric}"


def default_controllers() -> dict[str, Controller]:
    """The paper's two controllers with the gains of section 4.2 (T_s = 1 s).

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
        Simulated span and RK4 step [s].
    tol : float
        Convergence tolerance on ``|e1|`` [rad].
    chunk_size : int
        Samples per chunk (part of the run's identity, see :mod:`flexjoint.studies.runner`).
    command : {"plan", "eq18"}
        What the motor tracks: the plan itself (``"plan"``, the paper's §4.2; a flatness plan
        then carries its own gravity term) or the eq. 18 command ``ϑ̃ + (Mgl/K) sin η`` with
        the measured link angle (``"eq18"``; derivatives from the measured η̇ and the
        nominal-model η̈), which makes eq. 17 exact in the nominal plant for every planner.
    x0 : {"rest_at_zero", "on_reference"}
        Initial state: plant at rest at 0 rad (the paper's §4.2 reading, e1(0) = ϑ̃(0)) or
        motor at rest on ϑ̃(0) with the link at the perturbed static equilibrium.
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

    def to_dict(self) -> dict[str, Any]:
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
    """Draw ``size`` samples: plant parameters and disturbance parameters (arrays)."""
    out: dict[str, np.ndarray] = {}
    s = config.spread
    for name in PERTURBABLE:
        nom = getattr(nominal, name)
        if name in config.perturb and s > 0:
            if config.distribution == "uniform":
                f = rng.uniform(1.0 - s, 1.0 + s, size)
            else:
                f = 1.0 + np.clip(rng.normal(0.0, s / 2, size), -1.5 * s, 1.5 * s)
        else:
            f = np.ones(size)
        out[name] = nom * f
    out["step_amplitude_Nm"] = config.step_amplitude * rng.uniform(-1.0, 1.0, size)
    out["step_time_s"] = rng.uniform(0.0, config.t_end, size)
    out["sin_frequency_rad_s"] = 2 * math.pi * rng.uniform(*config.sin_band, size)
    out["sin_phase_rad"] = rng.uniform(0.0, 2 * math.pi, size)
    out["noise_phases_rad"] = rng.uniform(0.0, 2 * math.pi, (size, config.noise_components))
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


# ----------------------------------------------------------------------- integration
def perturbed_plants(nominal: JointParams, inputs: dict[str, np.ndarray]
                     ) -> tuple[JointParams, ...]:
    """The true plant of every sample (``inputs[name][i]`` for K, J_m, J_l, Mgl)."""
    vals = {n: np.asarray(inputs[n], dtype=float).reshape(-1) for n in PERTURBABLE}
    size = vals["K"].size
    return tuple(nominal.replace(**{n: float(vals[n][i]) for n in PERTURBABLE})
                 for i in range(size))


def simulate_perturbed(controller: Controller, nominal: JointParams, reference: Trajectory,
                       config: MonteCarloConfig, inputs: dict[str, np.ndarray], *,
                       method: str = "auto-fixed") -> dict[str, np.ndarray]:
    """Closed loop for a batch of perturbed plants (RK4, step ``config.dt``).

    ``controller`` uses ``nominal`` in its law; plant ``i`` has ``inputs[name][i]`` and the
    disturbance :func:`sample_disturbance` ``(config, inputs, i)``. This is one batched
    :func:`flexjoint.simulate` call (``plant=`` the perturbed plants, ``params=nominal``,
    per-run disturbances, ``on_failure="flag"``): ``method="auto-fixed"`` runs the compiled RK4
    for polynomial plans with ``command="plan"`` and the numpy RK4 otherwise (flatness and
    shaped plans, the eq. 18 command), the same fixed-step scheme either way.

    Returns per-sample metrics: ``residual_rad``, ``convergence_time_s`` (nan = never),
    ``peak_torque_Nm``, ``max_error_rad`` and ``diverged`` (bool; its metrics are nan).
    """
    from flexjoint.analysis import metrics
    from flexjoint.analysis.robustness import compensated_plan
    from flexjoint.simulation import simulate

    plants = perturbed_plants(nominal, inputs)
    B = len(plants)
    eq18 = config.command == "eq18"
    plan = compensated_plan(reference) if eq18 else reference
    res = simulate(plants, controller, plan, model=nominal,
                   disturbance=[sample_disturbance(config, inputs, i) for i in range(B)],
                   t_span=(0.0, config.t_end), dt=config.dt, initial_condition=config.x0,
                   feedforward="measured" if eq18 else "none", on_failure="flag",
                   method=method)
    failed = res.failed
    # failed runs are NaN from the failure on: blank them before the metrics (set nan below)
    E = np.where(failed, 0.0, res.E)
    e1 = np.where(failed, 0.0, res.e1)
    tau = np.where(failed, 0.0, res.tau)
    resid = np.asarray(metrics.residual_vibration(res.t, E, plan.t_f)[1], dtype=float)
    conv = np.asarray(metrics.convergence_time(res.t, e1, config.tol), dtype=float)
    peak = np.max(np.abs(tau), axis=0)
    emax = np.max(np.abs(e1), axis=0)
    for arr in (resid, conv, peak, emax):
        arr[failed] = np.nan
    return {"residual_rad": resid.reshape(B), "convergence_time_s": conv.reshape(B),
            "peak_torque_Nm": peak.reshape(B), "max_error_rad": emax.reshape(B),
            "diverged": failed.reshape(B)}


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
        :class:`flexjoint.studies.runner.ChunkedRunResult` summary when written to a directory.
    """

    config: MonteCarloConfig
    seed: int
    controllers: tuple[str, ...]
    samples: dict[str, np.ndarray] = field(repr=False)
    reference: dict = field(default_factory=dict)
    run: dict | None = None

    def metric(self, controller: str, name: str) -> np.ndarray:
        """Per-sample values of ``name`` (one of METRICS) for ``controller``."""
        if controller not in self.controllers:
            raise InvalidParameterError(
                f"controller must be one of {', '.join(self.controllers)}, got {controller!r}"
            )
        if name not in METRICS:
            raise InvalidParameterError(f"metric must be one of {', '.join(METRICS)}, "
                                        f"got {name!r}")
        return self.samples[_col(controller, name)]

    def summary(self) -> dict[str, dict[str, dict[str, float | None]]]:
        """``{controller: {metric: {mean, std, min, p5..p99, max, n_valid}}}`` (nan -> None)."""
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
        return out

    def histograms(self, bins: int = 30) -> dict[str, dict[str, dict[str, list[float]]]]:
        """Histogram data ``{controller: {metric: {edges, counts}}}`` (``bins`` equal bins
        over each controller's own range of finite values; empty metrics are omitted)."""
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
        d: dict[str, Any] = {"config": self.config.to_dict(), "seed": self.seed,
                             "controllers": list(self.controllers),
                             "reference": self.reference, "summary": self.summary(),
                             "histograms": self.histograms(), "run": self.run}
        if samples:
            d["samples"] = {k: np.where(np.isfinite(v), v, np.nan).tolist()
                            if v.dtype.kind == "f" else v.tolist()
                            for k, v in self.samples.items()}
        return d


def run_montecarlo(config: MonteCarloConfig | None = None, *, params: JointParams | None = None,
                   reference: Trajectory | None = None,
                   controllers: dict[str, Controller] | None = None, seed: int = 0,
                   out_dir=None, resume: bool = False,
                   progress: Callable[[int, int], None] | None = None) -> MonteCarloResult:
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
        Default: both controllers of the paper (:func:`default_controllers`).
    seed : int
        Root seed (>= 0). The same seed gives bit-identical samples and metrics.
    out_dir : path, optional
        Write finished chunks there (:func:`flexjoint.studies.runner.run_chunked`); with ``resume``
        continue an interrupted run. Without it, chunks are computed in memory.
    progress : callable, optional
        ``progress(done, total)`` in samples (the CLI passes a progress bar).
    """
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
    names = tuple(controllers)

    def one_chunk(chunk) -> dict[str, np.ndarray]:
        inputs = sample_inputs(config, params, chunk.rng, chunk.size)
        out = dict(inputs)
        for name, ctrl in controllers.items():
            res = simulate_perturbed(ctrl, params, reference, config, inputs)
            for k, v in res.items():
                out[_col(name, k)] = v
        return out

    ref_desc = {"type": type(reference).__name__, "t_f_s": reference.t_f,
                "start_rad": reference.start, "end_rad": reference.end, "repr": repr(reference)}
    meta = {"config": config.to_dict(), "params": params.to_dict(), "reference": ref_desc,
            "controllers": {k: c.to_dict() for k, c in controllers.items()}}
    if out_dir is not None:
        from flexjoint.studies.runner import run_chunked

        run = run_chunked(one_chunk, config.n_samples, chunk_size=config.chunk_size,
                          out_dir=out_dir, seed=seed, resume=resume, progress=progress,
                          meta=meta)
        data = run.data
        run_info = run.to_dict()
    else:
        from flexjoint.studies.runner import Chunk, chunk_seed_sequence

        parts = []
        total = config.n_samples
        if progress is not None:
            progress(0, total)
        for idx, start in enumerate(range(0, total, config.chunk_size)):
            stop = min(total, start + config.chunk_size)
            ss = chunk_seed_sequence(seed, idx)
            parts.append(one_chunk(Chunk(idx, start, stop, ss, np.random.default_rng(ss))))
            if progress is not None:
                progress(stop, total)
        data = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
        run_info = None
    return MonteCarloResult(config=config, seed=seed, controllers=names, samples=data,
                            reference=ref_desc, run=run_info)
