"""The vocabulary of the command line, the config files, the sweeps and the app: every concept
declared once.

One :class:`Concept` per setting a user can name: its command-line option, its TOML key(s),
its sweep key (the option without ``--``), the value spellings (hyphenated words), the
default, the unit and the help text. The parsers of every ``flexjoint`` command
(:mod:`flexjoint.cli`), the TOML schema (:data:`flexjoint.config.SCHEMA`), ``docs/config.md``
and the app's labels are built from this table; a test walks every command's parser and
fails on any option or value that is not in it.

The library keeps its own identifiers (``initial_condition="rest_at_zero"``,
``solver="rk4-zoh-compiled"``); :func:`library_value` maps a command-line spelling to the
library's at the edge.

This module imports nothing from flexjoint (it sits below every layer that uses it).
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

__all__ = ["Concept", "CONCEPTS", "concept", "by_option", "by_toml", "by_sweep", "OPTIONS",
           "library_value", "cli_value", "suggest", "markdown_table", "X0_VALUES",
           "PLAN_FAMILIES", "FORMER", "default_for", "METHODS", "FEEDFORWARD",
           "ARM_CONTROLLERS", "CONTROLLERS"]

INF = float("inf")


@dataclass(frozen=True)
class Concept:
    """One setting: how the command line, the TOML files and the sweeps spell it.

    Attributes
    ----------
    name : str
        The concept's identifier in this table (``"x0"``, ``"stiffness"``).
    option : str or None
        The command-line option (``"--x0"``); None for a TOML-only key.
    toml : tuple of str
        ``"section.key"`` of every TOML table that holds it (``("plant.K",)``); empty when
        it is a command-line option only.
    kind : str
        ``float``, ``int``, ``choice``, ``bool``, ``bounds`` (two numbers), ``list``
        (several values), ``name`` (free word), ``path``, ``flag`` (an action switch).
    default : Any
        The one default (:attr:`defaults` lists the few command-specific exceptions).
    unit : str
        SI unit or ``deg`` (angles on the command line are degrees); empty when unitless.
    help : str
        One-line meaning.
    values : tuple of str
        The admissible spellings of a ``choice`` (a command may accept a subset).
    library : mapping
        Command-line spelling -> library identifier where they differ.
    range : tuple or None
        ``(lo, hi, lo_open, hi_open)`` of a number (None: any finite value).
    defaults : mapping
        ``command`` or ``"section.key"`` -> a default that differs, with the reason
        (``(value, why)``).
    sweep : bool
        Whether a sweep can set it (its sweep key is :attr:`sweep_key`).
    """

    name: str
    option: str | None
    toml: tuple[str, ...] = ()
    kind: str = "float"
    default: Any = None
    unit: str = ""
    help: str = ""
    values: tuple[str, ...] = ()
    library: Mapping[str, str] = field(default_factory=dict)
    range: tuple | None = None
    defaults: Mapping[str, tuple[Any, str]] = field(default_factory=dict)
    sweep: bool = False
    sweep_name: str | None = None

    @property
    def sweep_key(self) -> str | None:
        """The key of ``flexjoint sweep --grid/--random/--set``: the option without ``--``
        (:attr:`sweep_name` for a setting that only a sweep varies)."""
        if self.sweep_name:
            return self.sweep_name
        return self.option.removeprefix("--") if (self.sweep and self.option) else None

    def range_text(self) -> str:
        """``[0.001, 10000] s`` (the one range wording of every number)."""
        if self.range is None:
            return ""
        lo, hi, lo_open, hi_open = self.range
        left = "(" if lo_open else "["
        right = ")" if hi_open else "]"
        unit = f" {self.unit}" if self.unit else ""
        return f"{left}{_num(lo)}, {_num(hi)}{right}{unit}"


def _num(v: float) -> str:
    """As :func:`flexjoint.errors.check_in_range` writes a bound (one range wording)."""
    if v == INF:
        return "inf"
    if v == -INF:
        return "-inf"
    return repr(v)


#: initial-state readings of section 4.2 (``--x0``), command-line spelling -> library
X0_VALUES = ("rest-at-zero", "on-reference")
_X0_LIBRARY = {"rest-at-zero": "rest_at_zero", "on-reference": "on_reference"}
#: plan families of one joint and of an arm's joints (``--plan``)
PLAN_FAMILIES = ("hotp", "quintic", "cubic", "flat9")
#: integrators of ``--method``: the controller's sample time picks the model (``rk4`` with
#: ``--sample-time 5e-4`` is the sampled loop, library ``rk4-zoh``)
METHODS = ("auto", "rk4", "rk4-compiled", "dopri-compiled", "dop853-compiled", "scipy")
#: the integrators of the reproduction (its sampled model is named by the method: it has no
#: ``--sample-time``)
REPRODUCE_METHODS = ("auto", "rk4-zoh-compiled", "rk4-compiled", "rk4-zoh", "rk4")
#: motor reference of the arm loops and of the exported C controller (``--feedforward``)
FEEDFORWARD = ("exact", "static", "none")
CONTROLLERS = ("fixed-time", "finite-time")
ARM_CONTROLLERS = ("fixed-time", "finite-time", "pd-gravity", "pd-feedforward")

_TF_WHY = "outside it the plan's derivatives or ω·t_f leave the meaningful double range"
_GAIN = 1e6
_DT_OPEN = (0.0, 0.1, True, False)
_POS = (0.0, INF, True, True)
_NONNEG = (0.0, INF, False, True)
_UNIT_OPEN = (0.0, 1.0, True, True)
_ANGLE = (-3600.0, 3600.0, False, False)
_SWEEP = True

C = Concept
#: every concept, in help order (plant, plan, controller, simulation, studies, output, arms)
CONCEPTS: tuple[Concept, ...] = (
    # ------------------------------------------------------------------ plant
    C("K", "--K", ("plant.K",), default=120.0, unit="N·m/rad", range=(1e-6, 1e9, True, False),
      help="joint stiffness (Table 1)", sweep=_SWEEP),
    C("J_m", "--Jm", ("plant.J_m",), default=10.0, unit="kg·m²",
      range=(1e-6, 1e6, True, False), help="motor rotor inertia", sweep=_SWEEP),
    C("J_l", "--Jl", ("plant.J_l",), default=8.0, unit="kg·m²", range=(1e-6, 1e6, True, False),
      help="link inertia", sweep=_SWEEP),
    C("Mgl", "--Mgl", ("plant.Mgl",), default=10.0, unit="N·m", range=(0.0, 1e6, False, False),
      help="gravity torque amplitude M·g·l (0 disables gravity)", sweep=_SWEEP),
    # ------------------------------------------------------------------ plan
    C("plan", "--plan", ("trajectory.plan", "montecarlo.plan"), kind="choice", default="hotp",
      values=PLAN_FAMILIES,
      help="motor plan family (one joint: hotp, quintic, cubic; an arm's joints: flat9, "
           "quintic, hotp, cubic; montecarlo and the compare commands: a planner name)",
      defaults={"montecarlo.plan": ("paper", "eq. 58, the plan the paper tracks"),
                "arm": ("flat9", "zero derivatives 1-4 at both ends, as the exact "
                                 "feed-forward needs")}, sweep=_SWEEP),
    C("eps6", "--eps6", ("trajectory.eps6",), default=4.2146e-3,
      range=(-1e3, 1e3, False, False),
      help="free HOTP coefficient ε6 (eq. 47); default: the value of eq. 58, the plan the "
           "paper tracks (its PSO table prints 0.0039761 for the same t_f)", sweep=_SWEEP),
    C("tf", "--tf", ("trajectory.tf", "montecarlo.plan_tf"), default=2.928, unit="s",
      range=(1e-3, 1e4, False, False), help="plan duration t_f (section 4.1 optimum, eq. 58)",
      defaults={"montecarlo.plan_tf": (None, "absent: 3 s for a plan other than 'paper'"),
                "arm": (1.5, "the arm move's duration")}, sweep=_SWEEP),
    C("start", "--start", ("trajectory.start_deg",), default=5.0, unit="deg",
      range=_ANGLE, help="start angle(s), one per joint (section 4.2 Case 1: η0 = 5°)",
      defaults={"arm": (0.0, "every joint at 0")}, sweep=_SWEEP),
    C("goal", "--goal", ("trajectory.goal_deg",), default=45.0, unit="deg",
      range=_ANGLE, help="goal angle(s), one per joint (ηf; required for arms)",
      defaults={"arm": (None, "required")}, sweep=_SWEEP),
    # ------------------------------------------------------------------ controller
    C("controller", "--controller", ("controller.kind", "montecarlo.controller"),
      kind="choice", default="fixed-time", values=(*ARM_CONTROLLERS, "both"),
      help="control law: fixed-time (eq. 54), finite-time (eq. 59); arms also pd-gravity, "
           "pd-feedforward; montecarlo also both",
      defaults={"montecarlo.controller": ("both", "the paper compares both"),
                "arm": ("pd-feedforward", "stable over K × [0.8, 1.2] on every shipped arm")},
      sweep=_SWEEP),
    C("sample_time", "--sample-time", ("controller.sample_time",), default=5e-4, unit="s",
      range=(0.0, 1.0, False, False),
      help="sample time of the digital controller (zero-order hold; 0 = the continuous "
           "idealisation; default 5e-4 s = 2 kHz)", sweep=_SWEEP),
    C("alpha", "--alpha", ("controller.alpha",), default=0.6, range=_UNIT_OPEN,
      help="fixed-time exponent α, 0 < α < 1 (eq. 49)", sweep=_SWEEP),
    C("xi", "--xi", ("controller.xi",), default=0.55, range=(1e-6, 1e3, False, False),
      help="switching width ξ of eq. 50 (doubtful outside (0, 1/e))", sweep=_SWEEP),
    C("Te", "--Te", ("controller.Te",), default=0.3, unit="s", range=(1e-3, 1e4, False, False),
      help="fixed-time parameter T_e, 0 < T_e < T_s", sweep=_SWEEP),
    C("Ts", "--Ts", ("controller.Ts",), default=1.0, unit="s", range=(1e-3, 1e4, False, False),
      help="fixed-time bound T_s > T_e", sweep=_SWEEP),
    C("alpha_s", "--alpha-s", ("controller.alpha_s",), default=0.1, range=_UNIT_OPEN,
      help="reaching-law exponent α_s, 0 < α_s < 1 (eq. 54)", sweep=_SWEEP),
    C("fe1", "--fe1", ("controller.fe1",), kind="choice", default="c1", values=("c1", "literal"),
      help="form of f(e1) in eq. 50: c1 (continuously differentiable) or literal (as "
           "printed, discontinuous at |e1| = ξ)", sweep=_SWEEP),
    C("q1", "--q1", ("controller.q1",), default=70.0, range=(0.0, _GAIN, True, False),
      help="finite-time gain q1 (eq. 60)", sweep=_SWEEP),
    C("q2", "--q2", ("controller.q2",), default=90.0, range=(0.0, _GAIN, True, False),
      help="finite-time gain q2 (eq. 60)", sweep=_SWEEP),
    C("alpha1", "--alpha1", ("controller.alpha1",), default=0.2, range=_UNIT_OPEN,
      help="finite-time exponent α1, 0 < α1 < 1 (eq. 60)", sweep=_SWEEP),
    C("alpha2", "--alpha2", ("controller.alpha2",), default=0.3, range=_UNIT_OPEN,
      help="finite-time exponent α2, 0 < α2 < 1 (eq. 60)", sweep=_SWEEP),
    C("kappa1", "--kappa1", ("controller.kappa1",), default=3.0, range=(0.0, _GAIN, False, False),
      help="finite-time switching gain κ1 (eq. 60)", sweep=_SWEEP),
    C("kappa2", "--kappa2", ("controller.kappa2",), default=1.0, range=(0.0, _GAIN, False, False),
      help="finite-time linear gain κ2 (eq. 60)", sweep=_SWEEP),
    C("omega_sgn", "--omega-sgn", ("controller.omega_sgn",), default=30.0,
      range=(0.0, _GAIN, True, False), help="slope ω of the smoothed sign of eq. 59",
      sweep=_SWEEP),
    C("feedforward", "--feedforward", kind="choice", default="exact",
      values=FEEDFORWARD,
      help="motor reference: exact (flatness: q_d + K⁻¹(M q_d'' + c + g)), static (eq. 18: "
           "q_d + K⁻¹ g(q_d)) or none (q_d)", sweep=_SWEEP),
    C("gravity_compensation", "--gravity-compensation", ("simulation.gravity_compensation",),
      kind="bool", default=False,
      help="track ϑ̃ + (Mgl/K) sin ϑ̃ (eq. 18 feed-forward) instead of ϑ̃", sweep=_SWEEP),
    C("torque_limit", "--torque-limit", kind="list", unit="N·m",
      range=_POS, help="motor torque limit per joint (one value: all joints; default: the "
                       "robot's, planar2 none)"),
    C("damping", "--damping", kind="list", default=0.0, unit="N·m·s/rad",
      range=_NONNEG, help="joint (spring) damping per joint (the exact feed-forward needs 0)",
      sweep=_SWEEP),
    # ------------------------------------------------------------------ simulation
    C("dt", "--dt", ("simulation.dt",), default=5e-4, unit="s", range=_DT_OPEN,
      help="fixed integration step (the report's 5e-4 s), 0 < dt < duration",
      defaults={"montecarlo": (1e-3, "1,000 closed loops per run: twice the report's step "
                                     "keeps a run to minutes"),
                "arm compare": (1e-3, "output spacing and fixed step of the comparison")},
      sweep=_SWEEP),
    C("duration", "--duration", ("simulation.duration",), default=6.0, unit="s", range=_POS,
      help="simulated time span (the report's 6 s)",
      defaults={"arm": (None, "tf + 1.5 s")}, sweep=_SWEEP),
    C("method", "--method", ("simulation.method",), kind="choice", default="auto",
      values=METHODS + tuple(m for m in REPRODUCE_METHODS if m not in METHODS),
      help="integrator (auto: the compiled RK4 of the sampled loop, or the continuous policy "
           "with --sample-time 0); the controller's --sample-time picks the sampled or the "
           "continuous model; reproduce names its model: rk4-zoh[-compiled] sampled, "
           "rk4[-compiled] continuous", sweep=_SWEEP),
    C("x0", "--x0", ("simulation.x0",), kind="choice", default="rest-at-zero",
      values=X0_VALUES, library=_X0_LIBRARY,
      help="initial state: rest-at-zero (the links at rest at 0 rad, held by the motors; one "
           "joint: e1(0) = start, the paper's section 4.2 reading) or on-reference (at rest "
           "on the plan's start, e1(0) = 0)", sweep=_SWEEP),
    C("tol", "--tol", ("simulation.tol",), default=1e-3, unit="rad", range=(0.0, 1.0, True, False),
      help="|e1| (and |s|) tolerance of the convergence/reaching times", sweep=_SWEEP),
    # ------------------------------------------------------------------ pso
    C("particles", "--particles", ("pso.particles",), kind="int", default=50,
      range=(1, 10**15, False, False), help="swarm size N (section 4.1)"),
    C("iterations", "--iterations", ("pso.iterations",), kind="int", default=100,
      range=(1, 10**15, False, False), help="number of PSO iterations",
      defaults={"reproduce": (60, "the report's PSO run (--quick: 15)")}),
    C("seed", "--seed", ("pso.seed", "montecarlo.seed"), kind="int", default=0,
      range=(0, 2**63 - 1, False, False),
      help="root seed of the random generator (recorded in results)",
      defaults={"reproduce": (2024, "the seed of the published report")}),
    C("eps6_bounds", "--eps6-bounds", ("pso.eps6_bounds",), kind="bounds", default=[0.0, 1.0],
      help="search interval of ε6 (section 4.1: [0, 1])"),
    C("tf_bounds", "--tf-bounds", ("pso.tf_bounds",), kind="bounds", default=[0.01, 5.0],
      unit="s", help="search interval of t_f, 0 < LO < HI (section 4.1: 0 < t_f < 5)"),
    C("w_max", "--w-max", ("pso.w_max",), default=0.8, range=_POS,
      help="initial inertia weight ω_max"),
    C("w_min", "--w-min", ("pso.w_min",), default=0.4, range=_POS,
      help="final inertia weight ω_min <= ω_max"),
    C("c1", "--c1", ("pso.c1",), default=2.0, range=_NONNEG,
      help="cognitive acceleration constant c1"),
    C("c2", "--c2", ("pso.c2",), default=2.0, range=_NONNEG,
      help="social acceleration constant c2"),
    # ------------------------------------------------------------------ montecarlo
    C("samples", "--samples", ("montecarlo.samples",), kind="int", default=1000,
      range=(1, 10**9, False, False), help="number of Monte Carlo samples (sweep: random "
                                           "draws per grid point)"),
    C("spread", "--spread", ("montecarlo.spread",), default=0.2, range=(0.0, 1.0, False, True),
      help="relative parameter spread, 0 <= spread < 1 (0.2 = ±20 %)"),
    C("distribution", "--distribution", ("montecarlo.distribution",), kind="choice",
      default="uniform", values=("uniform", "normal"),
      help="uniform on ±spread, or normal with σ = spread/2 (truncated)"),
    C("perturb", None, ("montecarlo.perturb",), kind="list", default=["K", "J_m", "J_l", "Mgl"],
      values=("K", "J_m", "J_l", "Mgl"), help="plant parameters to perturb"),
    C("step_amplitude", "--step-amplitude", ("montecarlo.step_amplitude",), default=1.0,
      unit="N·m", range=_NONNEG, help="max |step| of the disturbance torque"),
    C("sin_amplitude", "--sin-amplitude", ("montecarlo.sin_amplitude",), default=0.5,
      unit="N·m", range=_NONNEG, help="amplitude of the sinusoidal disturbance torque"),
    C("sin_band", None, ("montecarlo.sin_band",), kind="bounds", default=[0.2, 2.0], unit="Hz",
      help="frequency band of the sinusoid, 0 < LO <= HI"),
    C("noise_rms", "--noise-rms", ("montecarlo.noise_rms",), default=0.2, unit="N·m",
      range=_NONNEG, help="RMS of the band-limited noise torque"),
    C("noise_band", None, ("montecarlo.noise_band",), kind="bounds", default=[1.0, 20.0],
      unit="Hz", help="band of the noise, 0 < LO <= HI"),
    C("noise_components", None, ("montecarlo.noise_components",), kind="int", default=16,
      range=(1, 10**4, False, False), help="sinusoids making up the noise"),
    C("chunk_size", "--chunk-size", ("montecarlo.chunk_size",), kind="int", default=250,
      range=(1, 10**9, False, False),
      help="runs per resumable chunk file (part of the run's identity)",
      defaults={"sweep": (100, "runs per chunk of a sweep")}),
    C("motor_command", "--motor-command", ("montecarlo.motor_command",), kind="choice",
      default="plan", values=("plan", "eq18"),
      help="track the plan (paper §4.2) or the eq. 18 command with the measured link angle"),
    # ------------------------------------------------------------------ output and runs
    C("format", "--format", ("output.format",), kind="choice", default="png",
      values=("png", "svg", "pdf"), help="figure file format"),
    C("quick", "--quick", ("reproduce.quick",), kind="bool", default=False,
      help="coarser time step, shorter sweeps (tests, smoke runs)"),
    C("beyond", "--no-beyond", ("reproduce.beyond",), kind="bool", default=True,
      help="include the 'beyond the paper' section (--no-beyond: false)"),
    C("link_length", "--link-length", ("reproduce.link_length_m",), unit="m", range=_POS,
      help="link length converting the paper's millimetre claims (absent: not given)"),
    C("out", "--out", kind="path", help="output folder (an owned folder)"),
    C("force", "--force", kind="flag", help="replace what --out already holds"),
    C("resume", "--resume", kind="flag", help="continue an interrupted run in --out DIR"),
    C("json", "--json", kind="flag", help="print machine-readable JSON"),
    C("quiet", "--quiet", kind="flag", help="no progress output"),
    C("config", "--config", kind="path", help="read options from a TOML file"),
    C("plot", "--plot", kind="path", help="write a figure to FILE (.png, .svg or .pdf)"),
    C("save", "--save", kind="path", help="write the time histories to FILE (.npz or .json)"),
    C("animate", "--animate", kind="path", help="write an animation to FILE (.gif or .mp4)"),
    C("simulate", "--simulate", kind="flag",
      help="also integrate eq. 17 numerically (scipy solve_ivp, DOP853)"),
    C("max_steps", "--max-steps", kind="int", default=20_000_000,
      help="refuse runs of more than N integration steps (not part of the result)"),
    C("max_memory", "--max-memory", kind="name", default="2048MB",
      help="refuse runs estimated to need more than SIZE (512MB, 4GB; a bare number is MB)"),
    C("executor", "--executor", kind="choice", default="local", values=("local", "dask"),
      help="where chunks run: local (this process, every core) or dask"),
    C("workers", "--workers", kind="int", help="with --executor dask: N local worker processes"),
    C("scheduler", "--scheduler", kind="name",
      help="with --executor dask: the running scheduler at ADDRESS"),
    C("connect_timeout", "--connect-timeout", unit="s", range=_POS,
      help="with --scheduler: seconds to reach it before giving up (default 5)"),
    # ------------------------------------------------------------------ sweep
    C("sweep_command", "--command", kind="choice", default="track",
      values=("track", "arm-track"), help="what every run of a sweep is"),
    C("grid", "--grid", kind="list", help="grid axis KEY=LO:HI:N or KEY=a,b,c"),
    C("random", "--random", kind="list",
      help="random axis KEY=uniform:LO:HI, normal:MEAN:SD[:K] or loguniform:LO:HI"),
    C("set", "--set", kind="list", help="fix KEY=VALUE for every run"),
    C("list_options", "--list-options", kind="flag",
      help="print the keys a sweep can set, with their defaults"),
    # ------------------------------------------------------------------ arms
    C("robot", "--robot", kind="name", default="planar2",
      values=("planar2", "ur5", "panda"),
      help="built-in robot (planar2, ur5, panda), a URDF file or a TOML file of per-joint "
           "parameters", sweep=_SWEEP),
    C("stiffness", "--stiffness", kind="list", unit="N·m/rad", range=_POS,
      help="joint stiffness K per joint (overrides the robot's)"),
    C("motor_inertia", "--motor-inertia", kind="list", unit="kg·m²", range=_POS,
      help="motor inertia B per joint, reflected to the link side (overrides the robot's)"),
    C("allow_outside_limits", "--allow-outside-limits", kind="flag",
      help="accept poses outside the URDF joint limits"),
    C("q", "--q", kind="list", unit="deg", help="link angles, one per joint"),
    C("check_mujoco", "--check-mujoco", kind="flag",
      help="replay the applied torques open loop in MuJoCo"),
    C("settle", "--settle", unit="s", default=1.5, range=_POS,
      help="residual measurement window after the plan"),
    C("stiffness_band", "--stiffness-band", kind="bounds",
      default=[0.8, 1.2], help="relative stiffness scales LOW HIGH of the robustness band"),
    C("payload_scale", "--payload-scale", default=1.5, range=_POS,
      help="payload mass scale of the payload case", sweep=_SWEEP),
    C("sensitivity", "--sensitivity", kind="list", range=_POS,
      help="stiffness scales of the sensitivity curve"),
    C("min_duration", "--min-duration", kind="flag",
      help="also find the shortest duration per planner under the torque limits"),
    C("no_open_loop", "--no-open-loop", kind="flag", help="skip the open-loop replays"),
    C("no_mujoco", "--no-mujoco", kind="flag", help="skip the MuJoCo replay of the best plan"),
    C("stiffness_scale", None, default=1.0, range=_POS, sweep_name="stiffness-scale",
      help="sweep: the true joint stiffness as a multiple of the arm model's"),
    C("nominal_model", None, kind="bool", default=False, sweep_name="nominal-model",
      help="sweep: the controller's model equals the true (scaled) arm"),
    # ------------------------------------------------------------------ export-c
    C("stiffness_ratio", "--stiffness-ratio", range=_POS,
      help="pd-feedforward: the loop's stiffness ratio"),
    C("zeta", "--zeta", range=_POS, help="pd-feedforward: the loop's damping ratio"),
    C("prefix", "--prefix", kind="name", default="fj", help="C identifier prefix"),
    C("no_benchmark", "--no-benchmark", kind="flag", help="skip the compiled benchmark"),
    C("observer", "--observer", kind="choice", default="none",
      values=("none", "luenberger", "nonlinear"),
      help="export-c: also write the link-state observer (motor encoder only)"),
    C("observer_scale", "--observer-scale", default=10.0, range=_POS,
      help="export-c: observer poles -S·ω·(1, 1.15, 1.3, 1.45)"),
    # ------------------------------------------------------------------ digital
    C("rates", "--rates", kind="list", unit="kHz", help="digital: sample rates to study"),
    C("delays", "--delays", kind="list", help="digital: computation delays [samples]"),
    C("bits", "--bits", kind="list", help="digital: encoder resolutions [bit]"),
    C("sensing", "--sensing", kind="list", values=("full", "motor+observer"),
      help="digital: full state and/or motor encoder + observer"),
    C("friction", "--friction", kind="list", values=("off", "on"),
      help="digital: motor friction off and/or on"),
    C("scenario", "--scenario", kind="choice", default="both",
      values=("single", "planar2", "both"),
      help="digital: the §4.2 single joint, the planar2 move, or both"),
    C("tolerance", "--tolerance", default=0.10, range=_POS,
      help="digital: relative acceptance band around the continuous metrics (not --tol, "
           "the |e1| tolerance in rad)"),
    # ------------------------------------------------------------------ app
    C("port", "--port", kind="int", default=5006, help="TCP port (0 = a free port)"),
    C("host", "--host", kind="name", default="127.0.0.1", help="address to listen on"),
    C("no_browser", "--no-browser", kind="flag", help="do not open a browser window"),
    # ------------------------------------------------------------------ global
    C("debug", "--debug", kind="flag", help="show a traceback on internal errors"),
    C("version", "--version", kind="flag", help="print the version"),
    C("help", "--help", kind="flag", help="show the help"),
)
del C

_BY_NAME = {c.name: c for c in CONCEPTS}
_BY_OPTION = {c.option: c for c in CONCEPTS if c.option}
_BY_TOML = {t: c for c in CONCEPTS for t in c.toml}
_BY_SWEEP = {c.sweep_key: c for c in CONCEPTS if c.sweep_key}
#: every command-line option of every command
OPTIONS = frozenset(_BY_OPTION) | {"-h"}

if len(_BY_NAME) != len(CONCEPTS) or len(_BY_OPTION) != sum(1 for c in CONCEPTS if c.option):
    raise RuntimeError("vocabulary: a concept name or option is declared twice")


#: spellings that were renamed before the first release, for the hint of the unknown-option
#: error only ("did you mean --start?"): none of them is accepted
FORMER: dict[str, str] = {
    "--eta0": "--start", "--etaf": "--goal", "--trajectory": "--plan", "--planner": "--plan",
    "--planners": "--plan", "--initial-condition": "--x0", "--step": "--step-amplitude",
    "--sin": "--sin-amplitude", "--noise": "--noise-rms", "--band": "--stiffness-band",
    "--motor-reference": "--feedforward", "--command": "--motor-command",
}


def concept(name: str) -> Concept:
    """The concept called ``name``."""
    return _BY_NAME[name]


def by_option(option: str) -> Concept:
    """The concept of the command-line option ``option`` (``"--x0"``)."""
    return _BY_OPTION[option]


def by_toml(dotted: str) -> Concept:
    """The concept of TOML ``"section.key"``."""
    return _BY_TOML[dotted]


def by_sweep(key: str) -> Concept:
    """The concept of sweep key ``key`` (``"Jl"``)."""
    return _BY_SWEEP[key]


def default_for(c: Concept, *where: str) -> Any:
    """The default of ``c`` in the first of ``where`` (command or ``section.key``) that has
    its own, else the one default."""
    for w in where:
        if w in c.defaults:
            return c.defaults[w][0]
    return c.default


def library_value(name: str, value: Any) -> Any:
    """The library's identifier of command-line value ``value`` of concept ``name``
    (``library_value("x0", "rest-at-zero") == "rest_at_zero"``)."""
    return _BY_NAME[name].library.get(value, value) if isinstance(value, str) else value


def cli_value(name: str, value: Any) -> Any:
    """The command-line spelling of library value ``value`` (inverse of
    :func:`library_value`)."""
    if not isinstance(value, str):
        return value
    inverse = {v: k for k, v in _BY_NAME[name].library.items()}
    return inverse.get(value, value)


def suggest(word: str, candidates) -> str:
    """``"; did you mean '--duration'?"`` for the closest of ``candidates``, or ``""``."""
    close = difflib.get_close_matches(word, list(candidates), n=1, cutoff=0.6)
    return f"; did you mean {close[0]}?" if close else ""


def markdown_table() -> str:
    """The vocabulary as a Markdown table (concept, option, TOML, sweep key, values, default,
    unit, meaning): the generated part of ``docs/config.md``."""
    def cell(text: str) -> str:
        return text.replace("|", "\\|")

    lines = ["| concept | option | TOML | sweep key | values | default | unit | meaning |",
             "|---|---|---|---|---|---|---|---|"]
    for c in CONCEPTS:
        if c.kind == "flag" and c.name in ("help", "version", "debug"):
            continue
        toml = ", ".join(f"`{t}`" for t in c.toml) or "-"
        values = ", ".join(f"`{v}`" for v in c.values) or (c.range_text() or "-")
        default = "-" if c.default is None or c.kind == "flag" else f"`{c.default}`"
        lines.append(f"| {c.name} | {f'`{c.option}`' if c.option else 'TOML only'} | {toml} "
                     f"| {f'`{c.sweep_key}`' if c.sweep_key else '-'} | {cell(values)} | "
                     f"{cell(default)} | {c.unit or '-'} | {cell(c.help)} |")
    return "\n".join(lines)
