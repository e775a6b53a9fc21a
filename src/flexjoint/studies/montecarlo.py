"""Monte Carlo robustness study of the closed loop (beyond the paper).

Each sample perturbs the *plant* parameters K, J_m, J_l, Mgl (relative spread, uniform or
normal) and draws a motor-side disturbance ``d(t)`` (a step of random sign, size and onset,
a sinusoid of random frequency and phase, and band-limited noise: equal-amplitude
sinusoids on a frequency band with random phases). The controllers keep the *nominal*
model in ``φ = (K/J_m)(ϑ − η) + ϑ̃''`` and ``τ = −J_m u`` (they do not know the error):
this is what makes the study a robustness test. For polynomial plans (HOTP, quintic, cubic)
with ``command="plan"`` and the two NTSMC controllers, each chunk is packed into flat arrays
(vectorised: plants, disturbances, initial states) and run by the study kernels of
:mod:`flexjoint._compiled.study_kernels`, which reduce the metrics while integrating (memory
``O(chunk)``, no per-step buffer, no per-run Python object) with the integrator that
``simulate(solver="auto")`` picks for the law (:func:`study_integrator`, recorded in the
summary as ``integrators``): adaptive DOP853 (``error_norm="rms5"``, rtol 5e-8, the very
integrator of ``simulate``) with the metrics on its dense output every ``dt`` for the
fixed-time law, classical RK4 at ``dt`` for the finite-time law (``integrator="rk4"``: RK4
for both, the scheme before issue 13). Other plans (flatness,
shaped) and the eq. 18 command (``feedforward="measured"``) take one batched
:func:`flexjoint.simulate` call per chunk (the numpy RK4 at ``dt``).

Metrics per sample (:mod:`flexjoint.analysis.metrics`): residual vibration = oscillation amplitude
of ``E = η − ϑ`` after ``t_f`` (half peak-to-peak, eq. 4), convergence time of
``|e1| < tol`` (``nan`` if the error does not settle before the end), peak ``|τ_m|``.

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
    "simulate_chunk_compiled",
    "simulate_chunk_study",
    "study_integrator",
    "compiled_supported",
    "packed_disturbances",
    "MonteCarloTask",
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
INTEGRATORS = ("auto", "rk4")
#: tolerances, error norm and step budget of the adaptive study integrator: those of
#: ``simulate(solver="auto")`` for the fixed-time law (``dop853-compiled``, ``error_norm=
#: "rms5"``; tested equal to ``simulation.driver``'s)
AUTO_RTOL, AUTO_ATOL, AUTO_MAX_STEPS = 5e-8, 5e-10, 50_000
AUTO_ERROR_NORM = "rms5"


def _col(controller: str, metric: str) -> str:
    """Column name of a per-sample metric (identifiers only: ``fixed_time__residual_rad``)."""
    return f"{controller.replace('-', '_')}__{metric}"


#: the controller model of the study: its compiled chunk kernels integrate the continuous
#: loop, so every controller runs with ``sample_time = 0`` (recorded as ``sample_time_s``)
STUDY_SAMPLE_TIME = 0.0


def default_controllers() -> dict[str, Controller]:
    """The paper's two controllers with the gains of section 4.2 (T_s = 1 s), continuous
    (``sample_time = 0``: the study's model, :data:`STUDY_SAMPLE_TIME`).

    The paper's ξ = 0.55 is outside the (0, 1/e) of its own proof; the
    :class:`DoubtfulSettingWarning` this raises is silenced here on purpose (documented).
    """
    from flexjoint.control import FiniteTimeNTSMC, FixedTimeNTSMC

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        fixed = FixedTimeNTSMC(sample_time=STUDY_SAMPLE_TIME)
    return {"fixed-time": fixed, "finite-time": FiniteTimeNTSMC(sample_time=STUDY_SAMPLE_TIME)}


def _check_continuous(controller: Controller, where: str) -> None:
    """The compiled chunk kernels integrate the continuous loop: refuse a sampled law."""
    ts = float(getattr(controller, "sample_time", 0.0))
    if ts != STUDY_SAMPLE_TIME:
        raise InvalidParameterError(
            f"{where} integrates the continuous loop but the controller is sampled "
            f"(sample_time {ts:g} s); pass controller.with_sample_time(0.0)")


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
    integrator : {"auto", "rk4"}
        How the compiled chunks integrate (polynomial plans, ``command="plan"``; the other
        cases always take the numpy RK4 at ``dt``). ``"auto"`` (default): what
        ``simulate(solver="auto")`` picks for each law, i.e. adaptive DOP853
        (``error_norm="rms5"``, rtol 5e-8, atol 5e-10, as ``solver="auto"``) with the metrics
        on the dense output every ``dt`` for the fixed-time law, and classical RK4 at ``dt``
        with the law at every stage (``solver="rk4-compiled"``) for the finite-time law, both
        on the study kernels (metrics reduced in the kernel). ``"rk4"``: RK4 at ``dt`` for
        both laws on the full-buffer kernel with direct sines, bit-identical to the studies
        before issue 13 (what ``flexjoint reproduce`` uses, so its report does not move).
        See :func:`study_integrator`.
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
    # the study's model is the continuous loop (its compiled chunks are continuous kernels):
    # the numpy path integrates the same model
    res = simulate(plants, controller.with_sample_time(0.0), plan, model=nominal,
                   disturbance=[sample_disturbance(config, inputs, i) for i in range(B)],
                   t_span=(0.0, config.t_end), dt=config.dt, initial_condition=config.x0,
                   feedforward="measured" if eq18 else "none", on_failure="flag",
                   solver=method)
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


def compiled_supported(controller: Controller, reference: Trajectory,
                       config: MonteCarloConfig) -> bool:
    """Whether a chunk of this study runs on the compiled batch kernels."""
    from flexjoint.control import FiniteTimeNTSMC, FixedTimeNTSMC
    from flexjoint.trajectories.polynomial import PolynomialTrajectory

    try:
        import numba  # noqa: F401
    except ImportError:  # pragma: no cover - numba is a core dependency
        return False
    return (config.command == "plan" and type(controller) in (FixedTimeNTSMC, FiniteTimeNTSMC)
            and isinstance(reference, PolynomialTrajectory)
            and type(reference).evaluate is PolynomialTrajectory.evaluate)


def _static_link_angle(theta: np.ndarray, g: np.ndarray) -> np.ndarray:
    """η with ``η + g sin η = ϑ`` (Newton, the same iteration as the driver's)."""
    eta = np.array(np.broadcast_to(theta, np.broadcast_shapes(np.shape(theta), np.shape(g))))
    for _ in range(50):
        f = eta + g * np.sin(eta) - theta
        eta = eta - f / (1.0 + g * np.cos(eta))
    return eta


def packed_disturbances(config: MonteCarloConfig, inputs: dict[str, np.ndarray]
                        ) -> tuple[np.ndarray, np.ndarray]:
    """The kernels' disturbance rows ``(B, 2 + 3 (1 + m))`` and step times ``(B,)``, built
    vectorised (identical to :func:`~flexjoint.simulation.backends.compiled.pack_disturbance` of
    :func:`sample_disturbance` for every sample)."""
    step = np.asarray(inputs["step_amplitude_Nm"], dtype=float)
    B = step.size
    m = config.noise_components
    D = np.empty((B, 2 + 3 * (1 + m)))
    D[:, 0] = step
    D[:, 1] = inputs["step_time_s"]
    D[:, 2] = config.sin_amplitude
    D[:, 3] = inputs["sin_frequency_rad_s"]
    D[:, 4] = inputs["sin_phase_rad"]
    D[:, 5::3] = config.noise_rms * math.sqrt(2.0 / m)
    D[:, 6::3] = _noise_frequencies(config)
    D[:, 7::3] = inputs["noise_phases_rad"]
    step_times = np.where(step != 0.0, D[:, 1], math.inf)
    return D, step_times


def simulate_chunk_compiled(controller: Controller, nominal: JointParams,
                            reference: Trajectory, config: MonteCarloConfig,
                            inputs: dict[str, np.ndarray], *, n_threads: int | None = None
                            ) -> dict[str, np.ndarray]:
    """:func:`simulate_perturbed` on the compiled batch kernel, without Python objects per run.

    Same numbers as the :func:`flexjoint.simulate` path (``method="rk4-compiled"``, tested
    bit for bit): the chunk is packed into the kernel's flat arrays, run by
    ``rk4_batch`` (parallel over runs) and reduced to the per-sample metrics from the
    output buffers. Memory: ``B × N × 9 × 8`` bytes (``N = t_end/dt + 1`` saved steps).
    """
    import numba

    from flexjoint._compiled import closed_loop as kernels
    from flexjoint.analysis import metrics
    from flexjoint.simulation.backends.compiled import pack_controller, pack_reference

    _check_continuous(controller, "simulate_chunk_compiled")
    K = np.asarray(inputs["K"], dtype=float)
    B = K.size
    plants = np.empty((B, 6))
    for j, name in enumerate(PERTURBABLE):
        plants[:, j] = inputs[name]
    plants[:, 4] = nominal.K
    plants[:, 5] = nominal.J_m
    refc, refs = pack_reference(reference)
    refcs = np.ascontiguousarray(np.broadcast_to(refc, (B, *refc.shape)))
    refss = np.ascontiguousarray(np.broadcast_to(refs, (B, refs.size)))
    gains = np.ascontiguousarray(np.broadcast_to(pack_controller(controller), (B, 9)))
    dists, step_times = packed_disturbances(config, inputs)
    t0, t1 = 0.0, float(config.t_end)
    y0 = np.zeros((B, 5))
    if config.x0 == "on_reference":
        th0 = reference.evaluate(np.asarray(t0, dtype=float), order=2)[0]
        y0[:, 2] = th0
        y0[:, 0] = _static_link_angle(np.broadcast_to(th0, (B,)), plants[:, 3] / plants[:, 0])
    n_steps = int(math.ceil((t1 - t0) / config.dt - 1e-9))
    dt = (t1 - t0) / n_steps
    keep = np.arange(0, n_steps + 1, dtype=np.int64)
    t = t0 + keep * dt
    N = keep.size
    out_y = np.empty((B, N, 5))
    out_aux = np.empty((B, N, 4))
    status = np.zeros(B, dtype=np.int64)
    t_fail = np.zeros(B)
    qty = np.full(B, -1, dtype=np.int64)
    n_rhs = np.zeros(B, dtype=np.int64)
    old = numba.get_num_threads()
    if n_threads is not None:
        numba.set_num_threads(max(1, min(int(n_threads), kernels.max_threads())))
    try:
        kernels.rk4_batch(plants, refcs, refss, gains, dists, step_times, y0, t0, dt, n_steps,
                          keep, 1e6, out_y, out_aux, status, t_fail, qty, n_rhs)
    finally:
        numba.set_num_threads(old)
    failed = status != 0
    if failed.any():                          # rows after a failure were never written
        out_y[failed] = 0.0
        out_aux[failed] = 0.0
    E = (out_y[:, :, 0] - out_y[:, :, 2]).T            # (N, B) views: time first
    e1 = out_aux[:, :, 2].T
    resid = np.asarray(metrics.residual_vibration(t, E, reference.t_f)[1], dtype=float)
    conv = np.asarray(metrics.convergence_time(t, e1, config.tol), dtype=float)
    peak = np.max(np.abs(out_aux[:, :, 0]), axis=1)
    emax = np.max(np.abs(out_aux[:, :, 2]), axis=1)
    for arr in (resid, conv, peak, emax):
        arr[failed] = np.nan
    return {"residual_rad": resid.reshape(B), "convergence_time_s": conv.reshape(B),
            "peak_torque_Nm": peak.reshape(B), "max_error_rad": emax.reshape(B),
            "diverged": failed.reshape(B)}


def study_integrator(controller: Controller, config: MonteCarloConfig) -> dict[str, Any]:
    """How a compiled chunk integrates ``controller`` (recorded in the study's summary).

    ``config.integrator="auto"``: the choice of ``simulate(solver="auto")`` for the law
    (``controller.prefers_adaptive``: the fixed-time law is Lipschitz, the finite-time law
    is not) -- adaptive ``"dop853-compiled"`` (``error_norm="rms5"``) with the metrics on its
    dense output every ``config.dt``, or fixed-step ``"rk4-compiled"`` at ``config.dt``;
    ``"rk4"``: the fixed step for every law.
    """
    adaptive = config.integrator == "auto" and bool(getattr(controller, "prefers_adaptive",
                                                            False))
    # the chunk kernels integrate the continuous loop (the controller's sample time is 0)
    return {**_study_integrator(adaptive, config), "sample_time_s": STUDY_SAMPLE_TIME}


def _study_integrator(adaptive: bool, config: MonteCarloConfig) -> dict[str, Any]:
    if adaptive:
        return {"solver": "dop853-compiled", "error_norm": AUTO_ERROR_NORM, "rtol": AUTO_RTOL,
                "atol": AUTO_ATOL, "max_steps": AUTO_MAX_STEPS, "metric_grid_s": config.dt,
                "fallback": f"rk4-compiled at dt {config.dt:g} s if the step collapses",
                "kernel": "study_kernels.study_dop853_batch (closed_loop.dop853_integrate, "
                          "comb disturbance, metrics on its dense output)"}
    if config.integrator == "rk4":
        return {"solver": "rk4-compiled", "dt_s": config.dt, "metric_grid_s": config.dt,
                "kernel": "closed_loop.rk4_batch (full buffers, direct sines)"}
    return {"solver": "rk4-compiled", "dt_s": config.dt, "metric_grid_s": config.dt,
            "kernel": "study_kernels.study_rk4_batch (metrics in the kernel, rotated "
                      "phasors)"}


def _study_pack(nominal: JointParams, reference: Trajectory, config: MonteCarloConfig,
                inputs: dict[str, np.ndarray]):
    """The study kernels' arrays of one chunk (vectorised)."""
    from flexjoint._compiled.study_kernels import pack_comb

    K = np.asarray(inputs["K"], dtype=float)
    B = K.size
    plants = np.empty((B, 6))
    for j, name in enumerate(PERTURBABLE):
        plants[:, j] = inputs[name]
    plants[:, 4] = nominal.K
    plants[:, 5] = nominal.J_m
    step = np.asarray(inputs["step_amplitude_Nm"], dtype=float)
    m = config.noise_components
    dists = pack_comb(step, inputs["step_time_s"], config.sin_amplitude,
                      inputs["sin_frequency_rad_s"], inputs["sin_phase_rad"],
                      config.noise_rms * math.sqrt(2.0 / m) if m else 0.0,
                      _noise_frequencies(config), inputs["noise_phases_rad"])
    step_times = np.where(step != 0.0, np.asarray(inputs["step_time_s"], dtype=float),
                          math.inf)
    y0 = np.zeros((B, 5))
    if config.x0 == "on_reference":
        th0 = reference.evaluate(np.asarray(0.0, dtype=float), order=2)[0]
        y0[:, 2] = th0
        y0[:, 0] = _static_link_angle(np.broadcast_to(th0, (B,)), plants[:, 3] / plants[:, 0])
    return plants, dists, step_times, y0


def simulate_chunk_study(controller: Controller, nominal: JointParams, reference: Trajectory,
                         config: MonteCarloConfig, inputs: dict[str, np.ndarray], *,
                         n_threads: int | None = None) -> dict[str, np.ndarray]:
    """One chunk on the study kernels (:mod:`flexjoint._compiled.study_kernels`).

    The integrator is :func:`study_integrator`; the metrics are reduced inside the kernel
    (memory ``O(chunk)``, no per-step buffer). Equal to the metrics of
    ``simulate(plant_i, controller, reference, model=nominal, disturbance=sample_i,
    dt=config.dt)`` with ``solver="auto"`` (``config.integrator="auto"``) to the rounding
    of the disturbance evaluation (tested), and for the RK4 laws to
    :func:`simulate_chunk_compiled` likewise.
    """
    import numba

    from flexjoint._compiled import closed_loop as kernels
    from flexjoint._compiled import study_kernels as sk
    from flexjoint.simulation.backends.compiled import pack_controller, pack_reference

    _check_continuous(controller, "simulate_chunk_study")
    plants, dists, step_times, y0 = _study_pack(nominal, reference, config, inputs)
    B = plants.shape[0]
    refc, refs = pack_reference(reference)
    gains = pack_controller(controller)
    t0, t1 = 0.0, float(config.t_end)
    n_grid = int(math.ceil((t1 - t0) / config.dt - 1e-9))
    dt = (t1 - t0) / n_grid
    out_m = np.empty((B, sk.N_METRICS))
    status = np.zeros(B, dtype=np.int64)
    t_fail = np.zeros(B)
    n_rhs = np.zeros(B, dtype=np.int64)
    bound = 1e6
    how = study_integrator(controller, config)
    old = numba.get_num_threads()
    if n_threads is not None:
        numba.set_num_threads(max(1, min(int(n_threads), kernels.max_threads())))
    try:
        if how["solver"] == "dop853-compiled":
            t_f = float(reference.t_f)
            cand = np.stack([np.full(B, t_f), step_times], axis=1)
            inside = (cand > t0) & (cand < t1)
            cand = np.where(inside, cand, np.inf)
            cand.sort(axis=1)
            same = cand[:, 1] == cand[:, 0]           # step exactly at t_f: one break
            cand[same, 1] = np.inf
            n_breaks = np.isfinite(cand).sum(axis=1).astype(np.int64)
            breaks = np.ascontiguousarray(np.where(np.isfinite(cand), cand, 0.0))
            # simulate's output grid (backends.compiled: t0 + k dt, clipped at t1)
            t_eval = np.minimum(t0 + np.arange(n_grid + 1) * dt, t1)
            sk.study_dop853_batch(plants, refc, refs, gains, dists, step_times, y0, t0, t1,
                                  t_eval, breaks, n_breaks, AUTO_RTOL, AUTO_ATOL,
                                  AUTO_MAX_STEPS, t_f, config.tol, bound, out_m, status,
                                  t_fail, n_rhs)
            collapsed = np.flatnonzero((status == kernels.STATUS_STEP_UNDERFLOW)
                                       | (status == kernels.STATUS_MAX_STEPS))
            if collapsed.size:   # as simulate(solver="auto"): the fixed step instead
                idx = collapsed
                sub_m = np.empty((idx.size, sk.N_METRICS))
                sub_st = np.zeros(idx.size, dtype=np.int64)
                sk.study_rk4_batch(plants[idx], refc, refs, gains, dists[idx], step_times[idx],
                                   y0[idx], t0, dt, n_grid, t_f, config.tol, bound, sub_m,
                                   sub_st, np.zeros(idx.size), np.zeros(idx.size, np.int64))
                out_m[idx] = sub_m
                status[idx] = sub_st
        else:
            sk.study_rk4_batch(plants, refc, refs, gains, dists, step_times, y0, t0, dt,
                               n_grid, float(reference.t_f), config.tol, bound, out_m, status,
                               t_fail, n_rhs)
    finally:
        numba.set_num_threads(old)
    failed = status != 0
    out_m[failed] = np.nan
    return {"residual_rad": out_m[:, 0].copy(), "convergence_time_s": out_m[:, 1].copy(),
            "peak_torque_Nm": out_m[:, 2].copy(), "max_error_rad": out_m[:, 3].copy(),
            "diverged": failed}


@dataclass(frozen=True)
class MonteCarloTask:
    """One chunk of a Monte Carlo study (picklable: runs on process and Dask workers).

    ``task(chunk)`` draws the chunk's inputs from ``chunk.rng`` and returns the inputs and
    ``<controller>__<metric>`` columns.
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
            if compiled_supported(ctrl, self.reference, self.config):
                chunk = (simulate_chunk_compiled if self.config.integrator == "rk4"
                         else simulate_chunk_study)
                res = chunk(ctrl, self.params, self.reference, self.config, inputs,
                            n_threads=self.n_threads)
            else:
                res = simulate_perturbed(ctrl, self.params, self.reference, self.config,
                                         inputs)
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
            "controllers": {k: c.with_sample_time(STUDY_SAMPLE_TIME).to_dict()
                            for k, c in controllers.items()},
            "integrators": integrators_of(config, reference, controllers),
            "sampler": "flexjoint.studies.sampling.draw/1"}


def integrators_of(config: MonteCarloConfig, reference: Trajectory,
                   controllers: dict[str, Controller]) -> dict[str, dict[str, Any]]:
    """How each controller's runs are integrated: :func:`study_integrator` on the compiled
    path, else the numpy RK4 at ``config.dt`` (flatness/shaped plans, the eq. 18 command)."""
    out = {}
    for name, ctrl in controllers.items():
        if compiled_supported(ctrl, reference, config):
            out[name] = study_integrator(ctrl, config)
        else:   # the numpy path integrates the same model: the continuous loop
            out[name] = {"solver": "rk4", "dt_s": config.dt, "metric_grid_s": config.dt,
                         "sample_time_s": STUDY_SAMPLE_TIME}
    return out


def reference_description(reference: Trajectory) -> dict[str, Any]:
    return {"type": type(reference).__name__, "t_f_s": reference.t_f,
            "start_rad": reference.start, "end_rad": reference.end, "repr": repr(reference)}


def metric_columns(controllers) -> list[str]:
    """The per-sample metric columns of a study (what the summary needs)."""
    return [_col(c, m) for c in controllers for m in (*METRICS, "diverged")]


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
        Default: both controllers of the paper (:func:`default_controllers`). The study
        integrates the continuous loop: each runs with ``sample_time = 0``
        (``with_sample_time(0)``; ``integrators[name]["sample_time_s"]`` records it).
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
    # the study's model is the continuous loop (its chunk kernels): every controller runs
    # with sample_time 0, recorded as integrators[name]["sample_time_s"]
    controllers = {k: c.with_sample_time(STUDY_SAMPLE_TIME) for k, c in controllers.items()}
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
