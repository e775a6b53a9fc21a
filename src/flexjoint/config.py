"""TOML configuration files for every ``flexjoint`` command (stdlib :mod:`tomllib`).

A configuration file is a TOML document with one table per *section*; each command
accepts a fixed set of sections (:data:`COMMAND_SECTIONS`) and each section a fixed set
of keys (:data:`SCHEMA`). Unknown sections and keys are rejected by name with a close
match (``unknown key 'Tss' in [controller]; did you mean 'Ts'?``); every value is type
and range checked with the :mod:`flexjoint.errors` validators, so a bad file fails
before any computation starts, with :class:`~flexjoint.errors.InvalidParameterError`,
:class:`~flexjoint.errors.InvalidTypeError` or
:class:`~flexjoint.errors.UnknownOptionError` (all ``ValueError``/``TypeError``).

Units follow the command line: angles in **degrees** (keys end in ``_deg``), everything
else SI (s, N·m/rad, kg·m², N·m). An optional top-level ``command = "track"`` records which
command a file is meant for; loading it for another command is an error.

Typical use in a CLI handler::

    cfg = load_config(args.config, "track")          # only the values the file sets
    full = resolved_config("track", cfg, overrides)  # + defaults + explicit CLI values
    save_resolved(out_dir, full)                     # resolved_config.toml next to results

The resolved file is itself a valid config: ``flexjoint track --config
out/resolved_config.toml`` repeats the run. It contains no timestamps, so two identical
runs produce byte-identical files. The full schema is documented in ``docs/config.md``
(generated from :func:`schema_markdown`; a test keeps them in sync).
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import os
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from flexjoint._io import atomic_write_text
from flexjoint.errors import (
    InvalidParameterError,
    InvalidTypeError,
    UnknownOptionError,
    check_bounds,
    check_in_range,
    check_int,
    check_positive,
    check_real,
    reject_unknown,
    warn_doubtful,
)

__all__ = [
    "SCHEMA",
    "COMMAND_SECTIONS",
    "COMMAND_KEYS",
    "command_keys",
    "RESOLVED_FILENAME",
    "ConfigField",
    "load_config",
    "parse_config",
    "validate_config",
    "resolved_config",
    "save_resolved",
    "config_hash",
    "to_toml",
    "schema_markdown",
]

#: file name written by :func:`save_resolved`
RESOLVED_FILENAME = "resolved_config.toml"


# ---------------------------------------------------------------------------- validators
def _real(name: str, v: Any) -> float:
    return check_real(name, v)


def _positive(unit: str = "") -> Callable[[str, Any], float]:
    def check(name: str, v: Any) -> float:
        return check_positive(name, v, unit=unit)

    return check


def _nonneg(unit: str = "") -> Callable[[str, Any], float]:
    def check(name: str, v: Any) -> float:
        return check_in_range(name, v, 0.0, None, lo_open=False, unit=unit,
                              hint="pass a value >= 0")

    return check


def _open_unit(name: str, v: Any) -> float:
    return check_in_range(name, v, 0.0, 1.0)


def _int(minimum: int) -> Callable[[str, Any], int]:
    def check(name: str, v: Any) -> int:
        if isinstance(v, float):  # TOML distinguishes 50 and 50.0: accept only integers
            raise InvalidTypeError(
                f"{name} must be an integer >= {minimum}, got float {v!r}; write it without "
                "a decimal point"
            )
        return check_int(name, v, minimum=minimum)

    return check


def _choice(choices: tuple[str, ...]) -> Callable[[str, Any], str]:
    def check(name: str, v: Any) -> str:
        if not isinstance(v, str):
            raise InvalidTypeError(
                f"{name} must be a string, one of {', '.join(map(repr, choices))}; "
                f"got {type(v).__name__} {v!r}"
            )
        if v not in choices:
            import difflib

            close = difflib.get_close_matches(v, choices, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise InvalidParameterError(
                f"{name} must be one of {', '.join(map(repr, choices))}, got {v!r}{hint}"
            )
        return v

    return check


def _bounds(lo_above: float | None = None, unit: str = "",
            allow_equal: bool = False) -> Callable[[str, Any], list[float]]:
    """A ``[LO, HI]`` list, LO < HI (or LO <= HI), optionally LO > ``lo_above``."""

    def check(name: str, v: Any) -> list[float]:
        if not isinstance(v, (list, tuple)):
            raise InvalidTypeError(
                f"{name} must be a list [LO, HI] of two numbers, got {type(v).__name__} {v!r}"
            )
        if allow_equal and len(v) == 2 and v[0] == v[1]:
            lo = hi = check_real(f"{name}[0] (LO)", v[0])
        else:
            lo, hi = check_bounds(name, v, unit=unit)
        if lo_above is not None and not lo > lo_above:
            raise InvalidParameterError(
                f"{name} LO must be > {lo_above!r}{' ' + unit if unit else ''}, got {lo!r}; "
                f"raise the lower bound"
            )
        return [lo, hi]

    return check


def _str_list(choices: tuple[str, ...]) -> Callable[[str, Any], list[str]]:
    def check(name: str, v: Any) -> list[str]:
        if not isinstance(v, (list, tuple)) or not v:
            raise InvalidTypeError(
                f"{name} must be a non-empty list of strings from "
                f"{', '.join(map(repr, choices))}, got {v!r}"
            )
        one = _choice(choices)
        out = [one(f"{name}[{i}]", x) for i, x in enumerate(v)]
        if len(set(out)) != len(out):
            raise InvalidParameterError(f"{name} must not repeat entries, got {out!r}")
        return out

    return check


@dataclass(frozen=True)
class ConfigField:
    """One key of a config section: its default, validator and documentation."""

    default: Any
    check: Callable[[str, Any], Any]
    doc: str
    unit: str = ""


#: trajectory kinds understood by the commands (extended as trajectory families land)
TRAJECTORY_KINDS = ("hotp", "quintic", "cubic")
#: controller kinds: the paper's fixed-time NTSMC (eq. 54) and the finite-time NTSMC (eq. 59)
CONTROLLER_KINDS = ("fixed_time", "finite_time")
#: fixed-step integrators (the default) and the adaptive scipy reference
SIMULATION_METHODS = ("rk4", "euler", "rk45")
PARAMETER_NAMES = ("K", "J_m", "J_l", "Mgl")

F = ConfigField
#: section -> key -> field. Defaults are the paper's values (sections 4.1 and 4.2).
SCHEMA: dict[str, dict[str, ConfigField]] = {
    "plant": {
        "K": F(120.0, _positive("N·m/rad"), "joint stiffness (Table 1)", "N·m/rad"),
        "J_m": F(10.0, _positive("kg·m²"), "motor rotor inertia", "kg·m²"),
        "J_l": F(8.0, _positive("kg·m²"), "link inertia", "kg·m²"),
        "Mgl": F(10.0, _nonneg("N·m"), "gravity torque amplitude M·g·l (0 disables gravity)",
                 "N·m"),
    },
    "trajectory": {
        "kind": F("hotp", _choice(TRAJECTORY_KINDS), "motor plan: " + ", ".join(
            TRAJECTORY_KINDS)),
        "eps6": F(4.2146e-3, _real, "free HOTP coefficient ε6 (eq. 47; eq. 58 value)"),
        "tf": F(2.928, _positive("s"), "plan duration t_f (section 4.1 optimum)", "s"),
        "eta0_deg": F(5.0, _real, "initial angle η0", "deg"),
        "etaf_deg": F(45.0, _real, "target angle ηf", "deg"),
    },
    "controller": {
        "kind": F("fixed_time", _choice(CONTROLLER_KINDS),
                  "fixed_time (eq. 54) or finite_time (eq. 59)"),
        "alpha": F(0.6, _open_unit, "fixed-time exponent α, 0 < α < 1 (eq. 49)"),
        "xi": F(0.55, _positive(), "switching width ξ of eq. 50 (> 0; doubtful outside "
                "(0, 1/e))"),
        "Te": F(0.3, _positive("s"), "fixed-time parameter T_e, 0 < T_e < T_s", "s"),
        "Ts": F(1.0, _positive("s"), "fixed-time bound T_s > T_e", "s"),
        "alpha_s": F(0.1, _open_unit, "reaching-law exponent α_s, 0 < α_s < 1 (eq. 54)"),
        "q1": F(70.0, _positive(), "finite-time gain q1 (eq. 60)"),
        "q2": F(90.0, _positive(), "finite-time gain q2 (eq. 60)"),
        "alpha1": F(0.2, _open_unit, "finite-time exponent α1, 0 < α1 < 1 (eq. 60)"),
        "alpha2": F(0.3, _open_unit, "finite-time exponent α2, 0 < α2 < 1 (eq. 60)"),
        "kappa1": F(3.0, _nonneg(), "finite-time switching gain κ1 (eq. 60)"),
        "kappa2": F(1.0, _nonneg(), "finite-time linear gain κ2 (eq. 60)"),
        "omega_sgn": F(30.0, _positive(), "slope ω of the smoothed sign of eq. 59"),
    },
    "simulation": {
        "dt": F(1e-3, _positive("s"), "fixed integration step, 0 < dt < duration", "s"),
        "duration": F(5.0, _positive("s"), "simulated time span", "s"),
        "method": F("rk4", _choice(SIMULATION_METHODS),
                    "integrator: " + ", ".join(SIMULATION_METHODS)),
    },
    "pso": {
        "particles": F(50, _int(1), "swarm size N (section 4.1)"),
        "iterations": F(100, _int(1), "number of PSO iterations"),
        "seed": F(0, _int(0), "seed of the swarm's random generator (recorded in results)"),
        "eps6_bounds": F([0.0, 1.0], _bounds(), "search interval of ε6 (section 4.1: [0, 1])"),
        "tf_bounds": F([0.01, 5.0], _bounds(0.0, "s"),
                       "search interval of t_f, 0 < LO < HI (section 4.1: 0 < t_f < 5)", "s"),
        "w_max": F(0.8, _positive(), "initial inertia weight ω_max"),
        "w_min": F(0.4, _positive(), "final inertia weight ω_min <= ω_max"),
        "c1": F(2.0, _nonneg(), "cognitive acceleration constant c1"),
        "c2": F(2.0, _nonneg(), "social acceleration constant c2"),
    },
    "montecarlo": {
        "samples": F(1000, _int(1), "number of Monte Carlo samples"),
        "seed": F(0, _int(0), "root seed (each chunk's generator derives from (seed, chunk))"),
        "spread": F(0.2, lambda n, v: check_in_range(n, v, 0.0, 1.0, lo_open=False),
                    "relative parameter spread, 0 <= spread < 1 (0.2 = ±20 %)"),
        "distribution": F("uniform", _choice(("uniform", "normal")),
                          "uniform on ±spread, or normal with σ = spread/2 (truncated)"),
        "perturb": F(list(PARAMETER_NAMES), _str_list(PARAMETER_NAMES),
                     "plant parameters to perturb, from " + ", ".join(PARAMETER_NAMES)),
        "step_amplitude": F(1.0, _nonneg("N·m"), "max |step| of the disturbance", "N·m"),
        "sin_amplitude": F(0.5, _nonneg("N·m"), "sinusoidal disturbance amplitude", "N·m"),
        "sin_band": F([0.2, 2.0], _bounds(0.0, "Hz", allow_equal=True),
                      "frequency band of the sinusoid, 0 < LO <= HI", "Hz"),
        "noise_rms": F(0.2, _nonneg("N·m"), "RMS of the band-limited noise", "N·m"),
        "noise_band": F([1.0, 20.0], _bounds(0.0, "Hz", allow_equal=True),
                        "band of the noise, 0 < LO <= HI", "Hz"),
        "noise_components": F(16, _int(1), "sinusoids making up the noise"),
        "tol": F(1e-3, _positive("rad"), "convergence tolerance on |e1|", "rad"),
        "x0": F("on_reference", _choice(("on_reference", "rest_at_zero")),
                "initial state: motor at rest on the reference, or plant at rest at 0 rad"),
        "chunk_size": F(250, _int(1), "samples per resumable chunk file (part of the run's "
                        "identity)"),
    },
}
del F

#: command -> sections its config may contain
COMMAND_SECTIONS: dict[str, tuple[str, ...]] = {
    "vibration": ("plant", "trajectory"),
    "optimize": ("plant", "trajectory", "pso"),
    "track": ("plant", "trajectory", "controller", "simulation"),
    "compare": ("plant", "trajectory"),
    "montecarlo": ("plant", "trajectory", "simulation", "montecarlo"),
    "reproduce": ("plant", "trajectory", "controller", "simulation", "pso"),
}


#: command -> section -> the keys that command actually honours (sections not listed here
#: accept every key of the schema). A key a command would silently ignore is rejected:
#: ``[trajectory] kind`` for ``track`` (always the HOTP of eq. 58), ``[controller]`` for
#: ``montecarlo`` (the paper's two controllers), ...
COMMAND_KEYS: dict[str, dict[str, tuple[str, ...]]] = {
    "optimize": {"trajectory": ("kind",)},
    "track": {"trajectory": ("eps6", "tf", "eta0_deg", "etaf_deg")},
    "compare": {"trajectory": ("tf", "eta0_deg", "etaf_deg")},
    "montecarlo": {"trajectory": ("eta0_deg", "etaf_deg"), "simulation": ("dt",)},
}


def command_keys(command: str, section: str) -> tuple[str, ...]:
    """The keys of ``[section]`` that ``command`` accepts (in schema order)."""
    keys = COMMAND_KEYS.get(command, {}).get(section)
    return tuple(SCHEMA[section]) if keys is None else keys


def _check_command(command: str) -> str:
    if command not in COMMAND_SECTIONS:
        reject_unknown([command], COMMAND_SECTIONS, context="config commands")
    return command


# ---------------------------------------------------------------------------- loading
def parse_config(
    data: Mapping[str, Any], command: str, *, source: str = "config", warn: bool = True
) -> dict:
    """Validate an already-parsed mapping (same rules as :func:`load_config`).

    Returns ``{section: {key: value}}`` with only the keys present in ``data``,
    normalised (floats as ``float``, bounds as ``[lo, hi]`` lists).
    """
    _check_command(command)
    if not isinstance(data, Mapping):
        raise InvalidTypeError(f"{source} must be a TOML table, got {type(data).__name__}")
    data = dict(data)
    declared = data.pop("command", None)
    if declared is not None:
        if not isinstance(declared, str):
            raise InvalidTypeError(f"{source}: top-level 'command' must be a string, "
                                   f"got {declared!r}")
        _check_command(declared)
        if declared != command:
            raise InvalidParameterError(
                f"{source} is a configuration for command {declared!r}, not {command!r}; "
                f"run 'flexjoint {declared} --config ...' or change its 'command' key"
            )
    allowed = COMMAND_SECTIONS[command]
    reject_unknown(data, allowed, context=f"top level of {source} (sections of '{command}')")
    out: dict[str, dict[str, Any]] = {}
    for section, table in data.items():
        if not isinstance(table, Mapping):
            raise InvalidTypeError(
                f"{source}: [{section}] must be a table of keys, got {type(table).__name__} "
                f"{table!r}; write it as a [{section}] header followed by key = value lines"
            )
        fields = SCHEMA[section]
        reject_unknown(table, fields, context=f"[{section}]")
        allowed_keys = command_keys(command, section)
        for key in table:
            if key not in allowed_keys:
                raise UnknownOptionError(
                    f"key {key!r} in [{section}] is not used by '{command}' (its value would be "
                    f"ignored); remove it. [{section}] keys of '{command}': "
                    f"{', '.join(allowed_keys)}"
                )
        out[section] = {
            key: fields[key].check(f"[{section}] {key}", value) for key, value in table.items()
        }
    validate_config(out, warn=warn)
    return out


def load_config(path: str | os.PathLike, command: str) -> dict:
    """Read and validate a TOML configuration file for ``command``.

    Parameters
    ----------
    path : str or path-like
        The ``.toml`` file.
    command : str
        One of :data:`COMMAND_SECTIONS` (``"track"``, ``"optimize"``, ...).

    Returns
    -------
    dict
        ``{section: {key: value}}`` with only the values the file sets (defaults are
        added by :func:`resolved_config`, so that explicit CLI options can still win).

    Raises
    ------
    InvalidParameterError
        Missing/unreadable file, TOML syntax error, out-of-range value, wrong command.
    UnknownOptionError
        Unknown section or key (with a "did you mean" suggestion).
    InvalidTypeError
        A value of the wrong type (e.g. a string where a number is expected).
    """
    _check_command(command)
    p = Path(path)
    if not p.is_file():
        what = "is a directory" if p.is_dir() else "not found"
        raise InvalidParameterError(
            f"config file {str(p)!r} {what}; pass an existing .toml file "
            f"(see examples/ and docs/config.md)"
        )
    try:
        with p.open("rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise InvalidParameterError(f"config file {str(p)!r} is not valid TOML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidParameterError(f"config file {str(p)!r} cannot be read: {exc}") from None
    return parse_config(data, command, source=f"config file {str(p)!r}")


def _value(cfg: Mapping, section: str, key: str) -> Any:
    sec = cfg.get(section, {})
    return sec[key] if key in sec else SCHEMA[section][key].default


def validate_config(cfg: Mapping[str, Mapping[str, Any]], *, warn: bool = True) -> None:
    """Cross-field checks on a (partial) config; missing values take their defaults.

    ``T_s > T_e``, ``dt < duration``, ``w_min <= w_max``; warns
    (:class:`~flexjoint.errors.DoubtfulSettingWarning`) for a ``ξ`` set outside
    ``(0, 1/e)`` — the paper's own ξ = 0.55 — and for a zero-length move ``η0 = ηf``.
    """
    if "controller" in cfg:
        te, ts = _value(cfg, "controller", "Te"), _value(cfg, "controller", "Ts")
        if not ts > te:
            raise InvalidParameterError(
                f"[controller] Ts must be > Te (Assumption 3: T_s > T_e > 0), got Ts={ts!r} s, "
                f"Te={te!r} s; increase Ts or decrease Te"
            )
        xi = _value(cfg, "controller", "xi")
        kind = _value(cfg, "controller", "kind")
        xi_given = "xi" in cfg["controller"]
        if warn and xi_given and kind == "fixed_time" and not 0.0 < xi < 1.0 / math.e:
            warn_doubtful(
                f"[controller] xi = {xi!r} lies outside (0, 1/e) = (0, 0.3679) required after "
                "eq. 51 (the paper itself uses 0.55); results are computed but not covered "
                "by the paper's proof"
            )
    if "simulation" in cfg:
        dt, dur = _value(cfg, "simulation", "dt"), _value(cfg, "simulation", "duration")
        if not dt < dur:
            raise InvalidParameterError(
                f"[simulation] dt must be < duration, got dt={dt!r} s, duration={dur!r} s; "
                "use a smaller step (e.g. 1e-3 s) or a longer duration"
            )
    if "pso" in cfg:
        wmin, wmax = _value(cfg, "pso", "w_min"), _value(cfg, "pso", "w_max")
        if wmin > wmax:
            raise InvalidParameterError(
                f"[pso] w_min must be <= w_max, got w_min={wmin!r}, w_max={wmax!r}; swap them"
            )
    if warn and "trajectory" in cfg and (
        "eta0_deg" in cfg["trajectory"] or "etaf_deg" in cfg["trajectory"]
    ):
        if _value(cfg, "trajectory", "eta0_deg") == _value(cfg, "trajectory", "etaf_deg"):
            warn_doubtful("[trajectory] eta0_deg == etaf_deg: the plan does not move")


# ---------------------------------------------------------------------------- resolving
def resolved_config(
    command: str,
    cfg: Mapping[str, Mapping[str, Any]] | None = None,
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
) -> dict:
    """The complete configuration of a run: defaults < ``cfg`` < ``overrides``.

    Parameters
    ----------
    command : str
        The command (selects the sections, :data:`COMMAND_SECTIONS`).
    cfg : mapping, optional
        Values from :func:`load_config`.
    overrides : mapping, optional
        ``{section: {key: value}}`` set explicitly on the command line; validated
        like file values. ``None`` values are ignored (option not given).

    Doubtful-setting warnings are left to :func:`load_config` and the library
    constructors (no duplicates).

    Returns
    -------
    dict
        ``{"command": command, section: {key: value, ...}, ...}`` with every key of
        every section of the command, ready for :func:`save_resolved`.
    """
    _check_command(command)
    out: dict[str, Any] = {"command": command}
    for section in COMMAND_SECTIONS[command]:
        out[section] = {k: copy.deepcopy(SCHEMA[section][k].default)
                        for k in command_keys(command, section)}
    given = parse_config(dict(cfg or {}), command, source="config", warn=False)
    clean_over = {
        s: {k: v for k, v in (t or {}).items() if v is not None}
        for s, t in (overrides or {}).items()
    }
    over = parse_config(clean_over, command, source="command-line options", warn=False)
    for layer in (given, over):
        for section, table in layer.items():
            out[section].update(table)
    validate_config({k: v for k, v in out.items() if k != "command"}, warn=False)
    return out


def config_hash(cfg: Mapping[str, Any]) -> str:
    """SHA-256 (hex) of the canonical JSON form of ``cfg`` (key order irrelevant)."""
    text = json.dumps(cfg, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise InvalidParameterError(f"cannot write non-finite value {v!r} to TOML")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise InvalidTypeError(f"cannot write {type(v).__name__} {v!r} to TOML")


def to_toml(cfg: Mapping[str, Any], *, header: str = "") -> str:
    """Serialise a (resolved) config to TOML text that :func:`load_config` reads back."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    scalars = {k: v for k, v in cfg.items() if not isinstance(v, Mapping)}
    for k, v in scalars.items():
        lines.append(f"{k} = {_toml_value(v)}")
    for section, table in cfg.items():
        if not isinstance(table, Mapping):
            continue
        lines.append("")
        lines.append(f"[{section}]")
        for k, v in table.items():
            lines.append(f"{k} = {_toml_value(v)}")
    return "\n".join(lines).lstrip("\n") + "\n"


def save_resolved(out_dir: str | os.PathLike, cfg: Mapping[str, Any]) -> Path:
    """Write ``cfg`` atomically to ``out_dir/resolved_config.toml`` (created if needed).

    The file starts with a comment naming the flexjoint version and the config hash,
    holds no timestamp, and can be passed back with ``--config``.
    """
    from flexjoint._version import __version__

    header = (f"flexjoint {__version__} resolved configuration (defaults < config file < "
              f"command line)\nconfig_hash = {config_hash(cfg)}")
    return atomic_write_text(Path(out_dir) / RESOLVED_FILENAME, to_toml(cfg, header=header))


# ---------------------------------------------------------------------------- docs
def _md_cell(text: str) -> str:
    """``text`` safe inside a Markdown table cell (a bare ``|`` would split the cell)."""
    return text.replace("|", "\\|")


def schema_markdown() -> str:
    """The schema as Markdown tables (the body of ``docs/config.md``)."""
    lines = []
    for section, fields in SCHEMA.items():
        cmds = ", ".join(f"`{c}`" for c, s in COMMAND_SECTIONS.items() if section in s)
        lines += [f"### [{section}]", "", f"Used by: {cmds}.", "",
                  "| key | default | unit | meaning |", "|---|---|---|---|"]
        for key, f in fields.items():
            users = [c for c, secs in COMMAND_SECTIONS.items()
                     if section in secs and key in command_keys(c, section)]
            note = "" if len(users) == len([c for c, secs in COMMAND_SECTIONS.items()
                                            if section in secs]) else (
                " (only " + ", ".join(f"`{c}`" for c in users) + ")")
            lines.append(f"| `{key}` | `{_toml_value(f.default)}` | {f.unit or '-'} | "
                         f"{_md_cell(f.doc)}{note} |")
        lines.append("")
    return "\n".join(lines)
