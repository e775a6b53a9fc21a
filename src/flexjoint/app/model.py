"""The app's model layer: settings -> library objects -> simulation -> verdict numbers.

No Panel here: everything the browser shows is computed by :func:`evaluate` from a plain
settings mapping (field name -> value), with the same library calls as ``flexjoint
track`` (:func:`flexjoint.simulate` with ``solver="auto"``, the compiled kernels when the
plan is polynomial, and :func:`flexjoint.metrics.tracking_metrics` with the same output
resolution), so the numbers in the app, the CLI and the library agree exactly.

Units at this edge follow the CLI: angles in degrees (``*_deg`` fields), frequencies of the
sinusoidal disturbance in Hz, everything else SI. The library receives radians and rad/s.

Bad input never raises out of :func:`evaluate`: the library's own error message is
attached to the field it concerns (``Outcome.errors``) and no result is returned, so the
UI can keep showing the last valid plot.
"""

from __future__ import annotations

import math
import re
import time
import warnings
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flexjoint import vocabulary as _vocabulary

__all__ = [
    "FIELDS",
    "FieldSpec",
    "GROUPS",
    "defaults",
    "coerce",
    "Outcome",
    "evaluate",
    "landscape",
    "landscape_bounds",
    "track_config",
    "track_toml",
    "to_query",
    "from_query",
    "output_save_every",
]


@dataclass(frozen=True)
class FieldSpec:
    """One user-settable field of the app.

    ``kind`` is ``"float"``, ``"choice"`` or ``"bool"``; ``lo``/``hi``/``step`` are the
    slider's *suggested* range only (values outside it are passed to the library, which
    decides); ``slider`` says whether the UI shows a slider (else a number box).
    """

    name: str
    default: Any
    label: str
    group: str
    kind: str = "float"
    unit: str = ""
    lo: float | None = None
    hi: float | None = None
    step: float | None = None
    choices: tuple[str, ...] = ()
    slider: bool = False
    doc: str = ""


_F = FieldSpec
#: every field, in display order. Defaults: the paper's section 4.1/4.2 values.
FIELDS: dict[str, FieldSpec] = {f.name: f for f in (
    # plan
    _F("plan", "hotp", "plan", "plan", "choice",
       choices=("hotp", "quintic", "cubic", "flatness", "shaped"),
       doc="motor plan: HOTP (eq. 47), quintic (ε6 = 0), cubic, flatness-based link plan, "
           "or the HOTP convolved with an input shaper"),
    _F("shaper", "zv", "shaper (shaped plan)", "plan", "choice", choices=("zv", "zvd", "ei"),
       doc="input shaper designed for the model's ω = √(K/J_l)"),
    _F("eps6", 4.2146e-3, "ε6", "plan", lo=-1.0, hi=1.0, step=1e-3, slider=True,
       doc="free HOTP coefficient ε6 (eq. 47)"),
    _F("tf", 2.928, "t_f", "plan", unit="s", lo=0.5, hi=5.0, step=0.001, slider=True,
       doc="plan duration"),
    _F("eta0_deg", 5.0, "start η0", "plan", unit="deg", lo=-90.0, hi=90.0, step=0.5,
       slider=True),
    _F("etaf_deg", 45.0, "goal ηf", "plan", unit="deg", lo=-90.0, hi=90.0, step=0.5,
       slider=True),
    # controller
    _F("controller", "fixed_time", "controller", "controller", "choice",
       choices=("fixed_time", "finite_time"),
       doc="fixed-time NTSMC (eqs. 49-54) or finite-time NTSMC (eqs. 59-60)"),
    _F("alpha", 0.6, "α", "fixed_time", lo=0.05, hi=0.95, step=0.01, slider=True),
    _F("xi", 0.55, "ξ", "fixed_time", unit="rad", lo=0.05, hi=1.0, step=0.01, slider=True),
    _F("alpha_s", 0.1, "α_s", "fixed_time", lo=0.02, hi=0.95, step=0.01, slider=True),
    _F("Te", 0.3, "T_e", "fixed_time", unit="s", lo=0.05, hi=3.0, step=0.01, slider=True),
    _F("Ts", 1.0, "T_s", "fixed_time", unit="s", lo=0.1, hi=5.0, step=0.05, slider=True),
    _F("fe1", "c1", "f(e1) form", "fixed_time", "choice", choices=("c1", "literal")),
    _F("q1", 70.0, "q1", "finite_time"),
    _F("q2", 90.0, "q2", "finite_time"),
    _F("alpha1", 0.2, "α1", "finite_time"),
    _F("alpha2", 0.3, "α2", "finite_time"),
    _F("kappa1", 3.0, "κ1", "finite_time"),
    _F("kappa2", 1.0, "κ2", "finite_time"),
    _F("omega_sgn", 30.0, "ω (smoothed sign)", "finite_time"),
    # plant: the model (what the controller believes) and the true plant's deviation
    _F("K", 120.0, "K", "plant", unit="N·m/rad"),
    _F("J_m", 10.0, "J_m", "plant", unit="kg·m²"),
    _F("J_l", 8.0, "J_l", "plant", unit="kg·m²"),
    _F("Mgl", 10.0, "Mgl", "plant", unit="N·m"),
    _F("dK_pct", 0.0, "K mismatch", "plant", unit="%", lo=-50.0, hi=50.0, step=1.0,
       slider=True, doc="true K = (1 + x/100) · model K"),
    _F("dJ_m_pct", 0.0, "J_m mismatch", "plant", unit="%", lo=-50.0, hi=50.0, step=1.0,
       slider=True),
    _F("dJ_l_pct", 0.0, "J_l mismatch", "plant", unit="%", lo=-50.0, hi=50.0, step=1.0,
       slider=True),
    _F("dMgl_pct", 0.0, "Mgl mismatch", "plant", unit="%", lo=-50.0, hi=50.0, step=1.0,
       slider=True),
    # disturbance (motor side, unknown to the controller)
    _F("disturbance", "none", "disturbance", "disturbance", "choice",
       choices=("none", "step", "sinusoid")),
    _F("d_amp", 1.0, "amplitude", "disturbance", unit="N·m"),
    _F("d_time", 3.5, "step time", "disturbance", unit="s"),
    _F("d_freq", 0.5, "frequency", "disturbance", unit="Hz"),
    # initial condition and simulation
    _F("initial", "rest_at_zero", "initial condition", "simulation", "choice",
       choices=("rest_at_zero", "on_reference")),
    _F("gravity_compensation", False, "eq. 18 gravity feed-forward", "simulation", "bool"),
    # the defaults of `flexjoint track` (the vocabulary's), so the verdict at the app's
    # defaults is track's verdict at its defaults
    _F("duration", _vocabulary.concept("duration").default, "duration", "simulation",
       unit="s"),
    _F("dt", _vocabulary.concept("dt").default, "dt (step / output spacing)", "simulation",
       unit="s", doc="RK4 step, or output spacing of the adaptive solver (the default is "
                     "flexjoint track's, 5e-4 s)"),
    _F("tol", 1e-3, "tolerance |e1|", "simulation", unit="rad"),
)}
del _F

#: group -> heading shown in the UI
GROUPS = {
    "plan": "Plan",
    "controller": "Controller",
    "fixed_time": "Fixed-time gains",
    "finite_time": "Finite-time gains",
    "plant": "Plant (model; true = model × (1 + mismatch))",
    "disturbance": "Disturbance",
    "simulation": "Initial condition and simulation",
}


def defaults() -> dict[str, Any]:
    """The default settings (the paper's section 4.2, Case 1, T_s = 1 s)."""
    return {name: f.default for name, f in FIELDS.items()}


class _FieldError(Exception):
    def __init__(self, name: str, message: str):
        super().__init__(message)
        self.name = name
        self.message = message


def _coerce_one(spec: FieldSpec, value: Any) -> Any:
    """Text/number from a widget or URL -> the field's type, or :class:`_FieldError`."""
    if spec.kind == "bool":
        if isinstance(value, (bool, np.bool_)):
            return bool(value)
        text = str(value).strip().lower()
        if text in ("true", "1", "yes", "on"):
            return True
        if text in ("false", "0", "no", "off", ""):
            return False
        raise _FieldError(spec.name, f"{spec.name} must be true or false, got {value!r}")
    if spec.kind == "choice":
        text = str(value).strip().lower().replace("-", "_")
        if text not in spec.choices:
            raise _FieldError(spec.name, f"{spec.name} must be one of "
                                         f"{', '.join(spec.choices)}, got {value!r}")
        return text
    if value is None or (isinstance(value, str) and not value.strip()):
        raise _FieldError(spec.name, f"{spec.name} is empty; enter a number")
    if isinstance(value, bool):
        raise _FieldError(spec.name, f"{spec.name} must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise _FieldError(spec.name, f"{spec.name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise _FieldError(spec.name, f"{spec.name} must be finite, got {value!r}; "
                                     "pass a finite number")
    return v


def coerce(settings: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, str]]:
    """Fill defaults and convert types: ``(settings, errors)`` (errors per field)."""
    unknown = sorted(set(settings) - set(FIELDS))
    errors: dict[str, str] = {}
    if unknown:
        errors["_"] = f"unknown settings {', '.join(unknown)}; known: {', '.join(FIELDS)}"
    out = defaults()
    for name, spec in FIELDS.items():
        if name in settings:
            try:
                out[name] = _coerce_one(spec, settings[name])
            except _FieldError as exc:
                errors[name] = exc.message
    return out, errors


# library parameter names (as they appear in its messages) -> app field
_ALIASES = {"t_f": "tf", "T_s": "Ts", "T_e": "Te", "omega": "omega_sgn", "eta0": "eta0_deg",
            "etaf": "etaf_deg", "JointParams.K": "K", "JointParams.J_m": "J_m",
            "JointParams.J_l": "J_l", "JointParams.Mgl": "Mgl", "step_amplitude": "d_amp",
            "step_time": "d_time", "sin_amplitudes": "d_amp", "sin_frequencies": "d_freq"}


def _field_of(message: str, candidates: tuple[str, ...]) -> str:
    """The field (among ``candidates``) whose library name appears first in ``message``."""
    best, pos = candidates[0], math.inf
    names = {c: c for c in candidates}
    names.update({k: v for k, v in _ALIASES.items() if v in candidates})
    for lib_name, fld in names.items():
        m = re.search(rf"(?<![\w.]){re.escape(lib_name)}(?!\w)", message)
        if m and m.start() < pos:
            best, pos = fld, m.start()
    return best


@contextmanager
def _scope(fields: tuple[str, ...]) -> Iterator[None]:
    """Turn a library error raised inside into a :class:`_FieldError` on one of ``fields``."""
    from flexjoint.errors import FlexjointError

    try:
        yield
    except _FieldError:
        raise
    except (FlexjointError, ValueError, TypeError) as exc:
        msg = str(exc)
        raise _FieldError(_field_of(msg, fields), msg) from None


@dataclass
class Outcome:
    """What :func:`evaluate` returns.

    Attributes
    ----------
    settings : dict
        The coerced settings (defaults filled in).
    errors : dict
        Field name -> the library's error message (``"_"`` for a non-field error). Empty
        when the run succeeded.
    warnings : list of str
        Doubtful-setting warnings raised by the library (the paper's own ξ = 0.55 is not
        repeated, as in ``flexjoint track``).
    result : SimulationResult or None
    metrics : dict or None
        :func:`flexjoint.metrics.tracking_metrics` of the run.
    plan_residual_rad : float or None
        Closed-form residual amplitude of the plan on the *true* plant's linear link model
        (eq. 45, :func:`flexjoint.residual_vibration`) [rad].
    reference, model, plant : library objects of the run (or None)
    timings_s : dict
        ``build``, ``simulate`` and ``metrics`` wall times [s].
    """

    settings: dict[str, Any]
    errors: dict[str, str] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    result: Any = None
    metrics: dict[str, Any] | None = None
    plan_residual_rad: float | None = None
    reference: Any = None
    model: Any = None
    plant: Any = None
    timings_s: dict[str, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.errors and self.metrics is not None


#: most time steps (duration/dt) one update may take (about a second of compiled simulation)
MAX_STEPS = 1e6


def output_save_every(dt: float) -> int:
    """Samples kept per step: every step, as ``flexjoint track`` does (its metrics, e.g. the
    chattering index, are those of the full grid)."""
    return 1


def _build(s: dict[str, Any]):
    import flexjoint as fj
    from flexjoint.errors import DoubtfulSettingWarning
    from flexjoint.trajectories.shaping import make_shaper

    with _scope(("K", "J_m", "J_l", "Mgl")):
        model = fj.JointParams(K=s["K"], J_m=s["J_m"], J_l=s["J_l"], Mgl=s["Mgl"])
    pct = {"K": "dK_pct", "J_m": "dJ_m_pct", "J_l": "dJ_l_pct", "Mgl": "dMgl_pct"}
    if any(s[p] != 0.0 for p in pct.values()):
        changes = {k: getattr(model, k) * (1.0 + s[p] / 100.0) for k, p in pct.items()}
        with _scope(tuple(pct.values())):
            try:
                plant = fj.JointParams(**changes)
            except fj.InvalidParameterError as exc:
                bad = _field_of(str(exc), tuple(pct))
                raise _FieldError(pct[bad], f"true plant: {exc} (mismatch "
                                            f"{s[pct[bad]]:g} %)") from None
    else:
        plant = model
    eta0, etaf = math.radians(s["eta0_deg"]), math.radians(s["etaf_deg"])
    kind = s["plan"]
    with _scope(("tf", "eps6", "eta0_deg", "etaf_deg", "shaper")):
        if kind == "hotp":
            ref = fj.HOTP(s["eps6"], s["tf"], eta0, etaf)
        elif kind == "quintic":
            ref = fj.quintic(s["tf"], eta0, etaf)
        elif kind == "cubic":
            ref = fj.Cubic(s["tf"], eta0, etaf)
        elif kind == "flatness":
            ref = fj.FlatnessTrajectory(s["tf"], eta0, etaf, params=model)
        else:
            base = fj.HOTP(s["eps6"], s["tf"], eta0, etaf)
            ref = fj.ShapedTrajectory(base, make_shaper(s["shaper"], model.omega))
    with warnings.catch_warnings():
        if s["controller"] == "fixed_time":
            # the paper's own xi = 0.55 lies outside (0, 1/e): reported in the errata
            if math.isclose(s["xi"], 0.55):
                warnings.simplefilter("ignore", DoubtfulSettingWarning)
            with _scope(("alpha", "xi", "Ts", "Te", "alpha_s", "fe1")):
                ctrl = fj.FixedTimeNTSMC(alpha=s["alpha"], xi=s["xi"], T_e=s["Te"],
                                         T_s=s["Ts"], alpha_s=s["alpha_s"], fe1=s["fe1"])
        else:
            with _scope(("q1", "q2", "alpha1", "alpha2", "kappa1", "kappa2", "omega_sgn")):
                ctrl = fj.FiniteTimeNTSMC(q1=s["q1"], q2=s["q2"], alpha1=s["alpha1"],
                                          alpha2=s["alpha2"], kappa1=s["kappa1"],
                                          kappa2=s["kappa2"], omega=s["omega_sgn"])
    dist = None
    with _scope(("d_amp", "d_time", "d_freq")):
        if s["disturbance"] == "step":
            dist = fj.Disturbance(step_amplitude=s["d_amp"], step_time=s["d_time"])
        elif s["disturbance"] == "sinusoid":
            dist = fj.Disturbance(sin_amplitudes=[s["d_amp"]],
                                  sin_frequencies=[2.0 * math.pi * s["d_freq"]])
    from flexjoint.errors import check_positive

    for name, unit in (("duration", "s"), ("dt", "s"), ("tol", "rad")):
        with _scope((name,)):
            check_positive(name, s[name], unit=unit)
    if not s["duration"] > ref.t_f:
        raise _FieldError("duration", (
            f"duration must exceed the plan's end t_f = {ref.t_f:.6g} s (the residual "
            f"vibration is measured after t_f), got duration={s['duration']!r} s; increase "
            "duration or shorten t_f"))
    if not s["dt"] < s["duration"]:
        raise _FieldError("dt", f"dt must be < duration, got dt={s['dt']!r} s, "
                                f"duration={s['duration']!r} s")
    steps = s["duration"] / s["dt"]
    if steps > MAX_STEPS:
        raise _FieldError("duration", (
            f"duration/dt = {steps:.3g} time steps exceeds the app's limit of {MAX_STEPS:.0e} "
            "(it re-simulates on every change); shorten duration or increase dt, or run the "
            "long case with flexjoint track"))
    return model, plant, ctrl, ref, dist


def _simulate(model, plant, ctrl, ref, dist, s):
    """:func:`flexjoint.simulate` as ``flexjoint track`` calls it (+ mismatch/disturbance).

    ``solver="auto"`` (track's default ``--method auto``): the compiled kernels when the
    plan is polynomial (adaptive Dormand-Prince for the fixed-time law, RK4 for the
    finite-time law), the numpy RK4 otherwise; ``dt`` is the RK4 step or the adaptive
    solver's output spacing.
    """
    import flexjoint as fj

    kwargs: dict[str, Any] = dict(
        t_span=(0.0, s["duration"]), dt=s["dt"], solver="auto",
        initial_condition=s["initial"],
        feedforward="static" if s["gravity_compensation"] else "none",
        save_every=output_save_every(s["dt"]))
    if dist is not None:
        kwargs["disturbance"] = dist
    if plant is not model:
        kwargs["model"] = model  # simulate(true plant, ..., model=what the controller believes)
    return fj.simulate(plant, ctrl, ref, **kwargs)


def evaluate(settings: Mapping[str, Any]) -> Outcome:
    """Validate ``settings``, simulate, and compute the verdict numbers.

    Never raises for bad input: see :attr:`Outcome.errors`.
    """
    import flexjoint as fj
    from flexjoint.errors import DoubtfulSettingWarning, FlexjointError

    s, errors = coerce(settings)
    out = Outcome(settings=s, errors=errors)
    if errors:
        return out
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", DoubtfulSettingWarning)
        try:
            model, plant, ctrl, ref, dist = _build(s)
        except _FieldError as exc:
            out.errors[exc.name] = exc.message
            return out
        finally:
            out.warnings = [str(w.message) for w in caught
                            if issubclass(w.category, DoubtfulSettingWarning)]
    out.reference, out.model, out.plant = ref, model, plant
    t1 = time.perf_counter()
    try:
        res = _simulate(model, plant, ctrl, ref, dist, s)
    except (FlexjointError, ValueError, TypeError) as exc:  # e.g. divergence
        out.errors["_"] = str(exc)
        return out
    t2 = time.perf_counter()
    try:
        out.metrics = fj.metrics.tracking_metrics(res, ref.t_f, tol=s["tol"])
        out.plan_residual_rad = float(fj.residual_vibration(ref, plant).rad)
    except (FlexjointError, ValueError, TypeError) as exc:
        out.errors["_"] = str(exc)
        out.metrics = None
        return out
    out.result = res
    out.timings_s = {"build": t1 - t0, "simulate": t2 - t1,
                     "metrics": time.perf_counter() - t2}
    return out


def landscape_bounds(settings: Mapping[str, Any]) -> tuple[tuple[float, float],
                                                          tuple[float, float]]:
    """The (ε6, t_f [s]) window of the landscape: ε6 in [-1, 1] and t_f in [0.5, 5] s
    (the PSO's search box of section 4.1 inside it), widened to contain the current point."""
    e, t = settings["eps6"], settings["tf"]
    return ((min(-1.0, 1.2 * e), max(1.0, 1.2 * e)), (min(0.5, 0.9 * t), max(5.0, 1.1 * t)))


_LANDSCAPE_CACHE: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def landscape(omega: float, move_rad: float, *, eps6_range=(-1.0, 1.0), tf_range=(0.5, 5.0),
              n: int = 161) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closed-form residual-vibration amplitude of the HOTP over an (ε6, t_f) grid.

    Parameters
    ----------
    omega : float
        Link frequency √(K/J_l) [rad/s].
    move_rad : float
        Move η_f − η0 [rad] (the amplitude scales with it).
    eps6_range, tf_range : (float, float)
        Grid bounds (t_f in s).
    n : int
        Points per axis.

    Returns
    -------
    (eps6, tf, amplitude)
        1-D axes and the amplitude [rad], shape (n_tf, n_eps6) (:func:`flexjoint.hotp_residual`
        times ``|move_rad|``).
    """
    import flexjoint as fj

    key = (float(omega), float(move_rad), tuple(eps6_range), tuple(tf_range), int(n))
    hit = _LANDSCAPE_CACHE.get(key)
    if hit is None:
        e = np.linspace(*eps6_range, n)
        t = np.linspace(*tf_range, n)
        a = fj.hotp_residual(e[None, :], t[:, None], omega) * abs(move_rad)
        if len(_LANDSCAPE_CACHE) > 32:
            _LANDSCAPE_CACHE.clear()
        hit = _LANDSCAPE_CACHE[key] = (e, t, a)
    return hit


# ------------------------------------------------------------------------------ export
_CLI_FLAGS = {"initial": ("rest_at_zero", "--x0"), "fe1": ("c1", "--fe1"),
              "tol": (1e-3, "--tol")}


def track_config(settings: Mapping[str, Any]) -> tuple[dict, list[str], list[str]]:
    """The ``flexjoint track`` configuration of ``settings``.

    Returns
    -------
    (config, extra_args, not_replayable)
        ``config`` is a resolved ``track`` configuration (:func:`flexjoint.config.
        resolved_config`); ``extra_args`` the command-line options ``track`` needs on top
        of ``--config`` (settings its config schema has no key for: initial condition,
        f(e1) form, tolerance, gravity feed-forward); ``not_replayable`` names the settings
        ``track`` cannot express at all (plan other than HOTP/quintic, plant mismatch,
        disturbance): when it is non-empty the file does not reproduce the app's numbers.
    """
    from flexjoint.config import resolved_config

    s, errors = coerce(settings)
    if errors:
        from flexjoint.errors import InvalidParameterError

        raise InvalidParameterError("; ".join(errors.values()))
    missing = []
    if s["plan"] not in ("hotp", "quintic"):
        missing.append(f"plan = {s['plan']} (track plans the HOTP only)")
    for p in ("dK_pct", "dJ_m_pct", "dJ_l_pct", "dMgl_pct"):
        if s[p] != 0.0:
            missing.append(f"{p} = {s[p]:g} % (track simulates the nominal plant)")
    if s["disturbance"] != "none":
        missing.append(f"disturbance = {s['disturbance']} (track has no disturbance)")
    over = {
        "plant": {k: s[k] for k in ("K", "J_m", "J_l", "Mgl")},
        "trajectory": {"eps6": 0.0 if s["plan"] == "quintic" else s["eps6"], "tf": s["tf"],
                       "start_deg": s["eta0_deg"], "goal_deg": s["etaf_deg"]},
        # the active law's gains only (the other law's fields are not validated by a run;
        # the config gets their defaults)
        "controller": {"kind": s["controller"].replace("_", "-"), **{k: s[k] for k in (
            ("alpha", "xi", "Te", "Ts", "alpha_s") if s["controller"] == "fixed_time" else
            ("q1", "q2", "alpha1", "alpha2", "kappa1", "kappa2", "omega_sgn"))}},
        "simulation": {"dt": s["dt"], "duration": s["duration"], "method": "auto"},
    }
    cfg = resolved_config("track", None, over)
    extra = []
    for name, (default, flag) in _CLI_FLAGS.items():
        if s[name] != default:
            extra += [flag, repr(s[name]) if isinstance(s[name], float)
                      else str(s[name]).replace("_", "-")]   # the command line's spelling
    if s["gravity_compensation"]:
        extra.append("--gravity-compensation")
    return cfg, extra, missing


def track_toml(settings: Mapping[str, Any], filename: str = "flexjoint-app.toml") -> str:
    """TOML text of :func:`track_config`, headed by the command that replays it."""
    from flexjoint._version import __version__
    from flexjoint.config import config_hash, to_toml

    cfg, extra, missing = track_config(settings)
    cmd = " ".join(["flexjoint track --config", filename, *extra])
    lines = [f"flexjoint {__version__}: settings exported by 'flexjoint app'",
             f"config_hash = {config_hash(cfg)}", f"replay: {cmd}"]
    if missing:
        lines.append("NOT an exact replay: track cannot express " + "; ".join(missing))
    return to_toml(cfg, header="\n".join(lines))


def to_query(settings: Mapping[str, Any]) -> dict[str, str]:
    """The settings that differ from the defaults, as URL query strings."""
    s, _ = coerce(settings)
    out = {}
    for name, v in s.items():
        if v != FIELDS[name].default:
            out[name] = ("true" if v else "false") if isinstance(v, bool) else (
                repr(v) if isinstance(v, float) else str(v))
    return out


def from_query(query: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, str]]:
    """URL query -> (settings, errors); unknown keys are reported, not applied."""
    known = {k: (v[0] if isinstance(v, list) and v else v) for k, v in query.items()
             if k in FIELDS}
    s, errors = coerce(known)
    unknown = sorted(set(query) - set(FIELDS))
    if unknown:
        errors["_"] = f"ignored unknown URL settings: {', '.join(unknown)}"
    return s, errors
