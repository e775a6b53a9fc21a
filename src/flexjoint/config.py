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
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from flexjoint import vocabulary as V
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
    "check_applicable",
    "default_value",
    "CONDITIONAL_KEYS",
    "CONTROLLER_GAINS",
    "COMMAND_DEFAULTS",
    "save_resolved",
    "config_hash",
    "config_diff",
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


def _int(minimum: int, maximum: int | None = None) -> Callable[[str, Any], int]:
    def check(name: str, v: Any) -> int:
        if isinstance(v, float):  # TOML distinguishes 50 and 50.0: accept only integers
            raise InvalidTypeError(
                f"{name} must be an integer >= {minimum}, got float {v!r}; write it without "
                "a decimal point"
            )
        out = check_int(name, v, minimum=minimum)
        if maximum is not None and out > maximum:
            digits = len(str(out)) if out < 10**100 else "more than 100"
            shown = out if out < 10**30 else f"an integer of {digits} digits"
            raise InvalidParameterError(
                f"{name} must be an integer <= {maximum}, got {shown}; pass a smaller value"
            )
        return out

    return check


def _name(name: str, v: Any) -> str:
    if not isinstance(v, str) or not v.strip():
        raise InvalidTypeError(f"{name} must be a non-empty string, got {v!r}")
    return v


def _bool(name: str, v: Any) -> bool:
    if not isinstance(v, bool):
        raise InvalidTypeError(f"{name} must be true or false, got {type(v).__name__} {v!r}")
    return v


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
    """One key of a config section: its default, validator, documentation and CLI option.

    ``flag`` is the command-line spelling of the same setting (``--Jm`` for ``[plant]
    J_m``); one name, one value spelling and one default in every command and in TOML.
    """

    default: Any
    check: Callable[[str, Any], Any]
    doc: str
    unit: str = ""
    flag: str | None = None


def _limited(lo: float, hi: float, unit: str = "", *, lo_open: bool = False,
             why: str = "") -> Callable[[str, Any], float]:
    """A finite number in ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``): the range in which the
    computations stay meaningful in double precision (documented in docs/config.md)."""

    def check(name: str, v: Any) -> float:
        hint = f"pass a value in that range ({why})" if why else "pass a value in that range"
        return check_in_range(name, v, lo, hi, lo_open=lo_open, hi_open=False, unit=unit,
                              hint=hint)

    return check


#: trajectory kinds understood by the commands (``--plan`` of one joint)
TRAJECTORY_KINDS = ("hotp", "quintic", "cubic")
#: controller kinds: the paper's fixed-time NTSMC (eq. 54) and the finite-time NTSMC (eq. 59);
#: the same spelling as ``--controller``
CONTROLLER_KINDS = V.CONTROLLERS
#: every integrator of ``--method`` (the command-line spellings; the controller's sample
#: time picks the sampled or the continuous library backend)
SIMULATION_METHODS = V.concept("method").values
#: initial-condition readings of section 4.2 (``--x0``), command-line spellings
X0_READINGS = V.X0_VALUES
PARAMETER_NAMES = ("K", "J_m", "J_l", "Mgl")
#: controller keys that apply to each controller kind (the others are rejected)
CONTROLLER_GAINS: dict[str, tuple[str, ...]] = {
    "fixed-time": ("alpha", "xi", "Te", "Ts", "alpha_s", "fe1"),
    "finite-time": ("q1", "q2", "alpha1", "alpha2", "kappa1", "kappa2", "omega_sgn"),
}
#: (command, section, key) -> the values of a choice that command accepts (a subset of the
#: vocabulary's)
COMMAND_VALUES: dict[tuple[str, str, str], tuple[str, ...]] = {
    ("reproduce", "simulation", "method"): V.REPRODUCE_METHODS,
    **{(c, "simulation", "method"): V.METHODS for c in ("track", "montecarlo")},
}

_TF_WHY = V._TF_WHY

#: checks that a concept's kind and range do not say by themselves
_SPECIAL_CHECKS: dict[str, Callable[[str, Any], Any]] = {
    "trajectory.eps6": _limited(-1e3, 1e3, why="|ε6| <= 10 keeps the plan monotonic"),
    "trajectory.tf": _limited(1e-3, 1e4, "s", why=_TF_WHY),
    "montecarlo.plan_tf": _limited(1e-3, 1e4, "s", why=_TF_WHY),
    "trajectory.plan": _choice(TRAJECTORY_KINDS),
    "controller.kind": _choice(CONTROLLER_KINDS),
    "montecarlo.controller": _choice((*CONTROLLER_KINDS, "both")),
    "montecarlo.plan": _name,
    "montecarlo.perturb": _str_list(PARAMETER_NAMES),
    "pso.eps6_bounds": _bounds(),
    "pso.tf_bounds": _bounds(0.0, "s"),
    "montecarlo.sin_band": _bounds(0.0, "Hz", allow_equal=True),
    "montecarlo.noise_band": _bounds(0.0, "Hz", allow_equal=True),
    "montecarlo.spread": lambda n, v: check_in_range(n, v, 0.0, 1.0, lo_open=False),
}


def _check_of(c: V.Concept, dotted: str) -> Callable[[str, Any], Any]:
    """The validator of ``[section] key`` from its concept's kind and range."""
    if dotted in _SPECIAL_CHECKS:
        return _SPECIAL_CHECKS[dotted]
    if c.kind == "bool":
        return _bool
    if c.kind == "choice":
        return _choice(c.values)
    if c.kind == "int":
        lo, hi = c.range[0], c.range[1]
        return _int(int(lo), int(hi))
    lo, hi, lo_open, hi_open = c.range or (-math.inf, math.inf, True, True)
    if hi == math.inf:
        return _positive(c.unit) if lo_open else _nonneg(c.unit)
    if (lo, hi, lo_open, hi_open) == (0.0, 1.0, True, True):
        return _open_unit
    return _limited(lo, hi, c.unit, lo_open=lo_open)


#: the TOML keys of every section, in schema order (each one a concept of the vocabulary)
_SECTIONS = {
    "plant": ("K", "J_m", "J_l", "Mgl"),
    "trajectory": ("plan", "eps6", "tf", "start_deg", "goal_deg"),
    "controller": ("kind", "sample_time", "alpha", "xi", "Te", "Ts", "alpha_s", "fe1", "q1",
                   "q2", "alpha1", "alpha2", "kappa1", "kappa2", "omega_sgn"),
    "simulation": ("dt", "duration", "method", "x0", "tol", "gravity_compensation"),
    "pso": ("particles", "iterations", "seed", "eps6_bounds", "tf_bounds", "w_max", "w_min",
            "c1", "c2"),
    "montecarlo": ("samples", "seed", "spread", "distribution", "perturb", "step_amplitude",
                   "sin_amplitude", "sin_band", "noise_rms", "noise_band", "noise_components",
                   "chunk_size", "controller", "plan", "plan_tf", "motor_command"),
    "output": ("format",),
    "reproduce": ("quick", "beyond", "link_length_m"),
}


def _field(section: str, key: str) -> ConfigField:
    dotted = f"{section}.{key}"
    c = V.by_toml(dotted)
    default = V.default_for(c, dotted)
    doc = c.help
    if dotted in c.defaults:
        doc = f"{doc} ({c.defaults[dotted][1]})"
    return ConfigField(copy.deepcopy(default), _check_of(c, dotted), doc, c.unit, c.option)


#: section -> key -> field, built from :mod:`flexjoint.vocabulary` (one option name, one
#: default, one unit and one help text per concept). Defaults are the paper's values
#: (sections 4.1 and 4.2).
SCHEMA: dict[str, dict[str, ConfigField]] = {
    section: {key: _field(section, key) for key in keys} for section, keys in _SECTIONS.items()
}

#: command -> sections its config may contain
COMMAND_SECTIONS: dict[str, tuple[str, ...]] = {
    "vibration": ("plant", "trajectory"),
    "optimize": ("plant", "trajectory", "pso"),
    "track": ("plant", "trajectory", "controller", "simulation"),
    "compare": ("plant", "trajectory", "pso", "output"),
    "montecarlo": ("plant", "trajectory", "simulation", "montecarlo"),
    "reproduce": ("plant", "controller", "simulation", "pso", "output", "reproduce"),
}


#: command -> section -> the keys that command actually honours (sections not listed here
#: accept every key of the schema). A key a command would silently ignore is rejected:
#: ``[trajectory] kind`` for ``track`` (always the HOTP of eq. 58), ``[controller]`` for
#: ``montecarlo`` (the paper's two controllers), ...
COMMAND_KEYS: dict[str, dict[str, tuple[str, ...]]] = {
    "vibration": {"trajectory": ("plan", "eps6", "tf", "start_deg", "goal_deg")},
    "optimize": {"trajectory": ("plan",)},
    "track": {"trajectory": ("eps6", "tf", "start_deg", "goal_deg")},
    "compare": {"trajectory": ("tf", "start_deg", "goal_deg"), "pso": ("seed",)},
    "montecarlo": {"trajectory": ("start_deg", "goal_deg"), "simulation": ("dt", "x0", "tol")},
    "reproduce": {"controller": ("alpha", "xi", "Te", "alpha_s", "q1", "q2", "alpha1",
                                 "alpha2", "kappa1", "kappa2", "omega_sgn"),
                  "simulation": ("dt", "duration", "method"),
                  "pso": ("particles", "iterations", "seed")},
}

#: command -> (section, key) -> a default that differs from the schema's, with the reason
#: (from the vocabulary; listed in docs/config.md; everything else has one default in every
#: command)
COMMAND_DEFAULTS: dict[str, dict[tuple[str, str], tuple[Any, str]]] = {}
for _section, _keys in _SECTIONS.items():
    for _key in _keys:
        for _where, _value in V.by_toml(f"{_section}.{_key}").defaults.items():
            if _where in COMMAND_SECTIONS and _section in COMMAND_SECTIONS[_where]:
                COMMAND_DEFAULTS.setdefault(_where, {})[(_section, _key)] = _value
del _section, _keys, _key, _where, _value


#: why a command does not accept a section or key (added to the rejection message)
COMMAND_WHY: dict[str, dict[Any, str]] = {
    "reproduce": {
        "trajectory": "the paper fixes the plans of every figure (eqs. 56, 58, Table 2)",
        ("controller", "kind"): "reproduce always compares both controllers",
        ("controller", "Ts"): "the paper's scenarios use T_s = 1 s and 2 s (Figs. 9-12)",
        ("controller", "fe1"): "the figures show both forms of f(e1) (Figs. 3-4)",
        "pso": "the paper's search box and PSO schedule (w 0.8 -> 0.4, c1 = c2 = 2) are used",
    },
}


def _why(command: str, section: str, key: str | None = None) -> str:
    table = COMMAND_WHY.get(command, {})
    why = table.get((section, key)) or table.get(section)
    return f" ({why})" if why else ""


def default_value(command: str, section: str, key: str) -> Any:
    """The default of ``[section] key`` for ``command`` (:data:`COMMAND_DEFAULTS` first)."""
    special = COMMAND_DEFAULTS.get(command, {}).get((section, key))
    return copy.deepcopy(special[0] if special else SCHEMA[section][key].default)


def command_keys(command: str, section: str) -> tuple[str, ...]:
    """The keys of ``[section]`` that ``command`` accepts (in schema order)."""
    keys = COMMAND_KEYS.get(command, {}).get(section)
    return tuple(SCHEMA[section]) if keys is None else keys


def _check_command(command: str) -> str:
    if command not in COMMAND_SECTIONS:
        reject_unknown([command], COMMAND_SECTIONS, context="config commands")
    return command


#: keys that apply only when another key has one of some values: (section, key) ->
#: ((section, selector key), admissible selector values). A set key that does not apply is
#: rejected (never silently dropped): ``[trajectory] eps6`` with ``plan = "cubic"``,
#: ``[controller] Ts`` (``--Ts``) with the finite-time controller.
CONDITIONAL_KEYS: dict[tuple[str, str], tuple[tuple[str, str], tuple[str, ...]]] = {
    ("trajectory", "eps6"): (("trajectory", "plan"), ("hotp",)),
    **{("controller", k): (("controller", "kind"), (kind,))
       for kind, keys in CONTROLLER_GAINS.items() for k in keys},
}


def _applies(command: str, cfg: Mapping[str, Mapping[str, Any]], section: str,
             key: str) -> bool:
    cond = CONDITIONAL_KEYS.get((section, key))
    if cond is None:
        return True
    (s2, k2), values = cond
    if k2 not in command_keys(command, s2) or s2 not in COMMAND_SECTIONS[command]:
        return True  # the selector is fixed for this command (e.g. track: always the HOTP)
    sel = cfg.get(s2, {}).get(k2, default_value(command, s2, k2))
    return sel in values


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
    for section in data:
        if section in SCHEMA and section not in allowed and _why(command, section):
            raise UnknownOptionError(
                f"[{section}] cannot be set for '{command}' in {source}{_why(command, section)}"
                f"; remove it")
    reject_unknown(data, allowed, context=f"top level of {source} (sections of '{command}')")
    for section, table in data.items():
        if not isinstance(table, Mapping):
            raise InvalidTypeError(
                f"{source}: [{section}] must be a table of keys, got {type(table).__name__} "
                f"{table!r}; write it as a [{section}] header followed by key = value lines"
            )
    out: dict[str, dict[str, Any]] = {}
    for section, table in data.items():
        if section not in allowed:
            reject_unknown([section], allowed,
                           context=f"top level of {source} (sections of '{command}')")
        fields = SCHEMA[section]
        reject_unknown(table, fields, context=f"[{section}]")
        allowed_keys = command_keys(command, section)
        for key in table:
            if key not in allowed_keys:
                why = _why(command, section, key) or " (its value would be ignored)"
                raise UnknownOptionError(
                    f"key {key!r} in [{section}] is not used by '{command}'{why}; remove it. "
                    f"[{section}] keys of '{command}': {', '.join(allowed_keys)}"
                )
        out[section] = {
            key: _command_check(command, section, key, f"[{section}] {key}",
                                fields[key].check(f"[{section}] {key}", value))
            for key, value in table.items()
        }
    check_applicable(command, out, source=source)
    validate_config(out, warn=warn)
    return out


def _command_check(command: str, section: str, key: str, name: str, value: Any) -> Any:
    """``value`` if ``command`` accepts it (:data:`COMMAND_VALUES`), else the choice error."""
    allowed = COMMAND_VALUES.get((command, section, key))
    if allowed is not None and value not in allowed:
        _choice(allowed)(name, value)
    return value


def check_applicable(command: str, cfg: Mapping[str, Mapping[str, Any]], *,
                     source: str = "config", names: Mapping[tuple[str, str], str] | None = None,
                     merged: Mapping[str, Mapping[str, Any]] | None = None) -> None:
    """Reject a set key that does not apply (:data:`CONDITIONAL_KEYS`).

    ``cfg`` holds the keys that were set; ``merged`` (default ``cfg``) decides the selectors
    (e.g. the controller kind after merging file and command line); ``names`` maps
    ``(section, key)`` to how the user wrote it (``--Ts``).
    """
    merged = cfg if merged is None else merged
    names = names or {}
    for section, table in cfg.items():
        for key in table:
            if table[key] is None or _applies(command, merged, section, key):
                continue
            (s2, k2), values = CONDITIONAL_KEYS[(section, key)]
            sel = merged.get(s2, {}).get(k2, default_value(command, s2, k2))
            what = names.get((section, key), f"[{section}] {key} in {source}")
            flag = SCHEMA[s2][k2].flag
            sel_name = names.get((s2, k2)) or (
                flag if what.startswith("--") and flag else f"[{s2}] {k2}")
            raise InvalidParameterError(
                f"{what} does not apply to {sel_name} {sel} (only to "
                f"{' or '.join(values)}); remove it or change {sel_name}"
            )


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
    if str(path) == "":
        raise InvalidParameterError("--config needs a file name, got ''; pass a .toml file")
    if not p.is_file():
        what = "is a directory" if p.is_dir() else "not found"
        raise InvalidParameterError(
            f"config file {str(p)!r} {what}; pass an existing .toml file "
            f"('flexjoint {command} --help' names each option's TOML key; docs/config.md)"
        )
    from flexjoint._io import read_toml

    data = read_toml(p, "config file")   # every unreadable file: one line, exit 2
    return parse_config(data, command, source=f"config file {str(p)!r}")


def _value(cfg: Mapping, section: str, key: str) -> Any:
    sec = cfg.get(section, {})
    return sec[key] if key in sec else SCHEMA[section][key].default


def _origin(names: Mapping[tuple[str, str], str] | None, section: str, key: str) -> str:
    return (names or {}).get((section, key), f"[{section}] {key}")


def _pair(names, section: str, a: str, b: str) -> tuple[str, str]:
    """How to name two keys of one section in a cross-field error: ``[controller] Ts`` /
    ``Te`` when the user named neither, else each as the user wrote it."""
    names = names or {}
    if (section, a) not in names and (section, b) not in names:
        return f"[{section}] {a}", b
    return _origin(names, section, a), _origin(names, section, b)


def validate_config(cfg: Mapping[str, Mapping[str, Any]], *, warn: bool = True,
                    names: Mapping[tuple[str, str], str] | None = None) -> None:
    """Cross-field checks on a (partial or merged) config; missing values take defaults.

    ``T_s > T_e`` (fixed-time controller), ``dt < duration``, ``w_min <= w_max``; warns
    (:class:`~flexjoint.errors.DoubtfulSettingWarning`) for a ``ξ`` set outside
    ``(0, 1/e)`` — the paper's own ξ = 0.55 — and for a zero-length move ``η0 = ηf``.
    ``names`` maps ``(section, key)`` to the spelling the user gave (``--Te``).
    """
    if "controller" in cfg and _value(cfg, "controller", "kind") == "fixed-time":
        te, ts = _value(cfg, "controller", "Te"), _value(cfg, "controller", "Ts")
        if not ts > te:
            n_ts, n_te = _pair(names, "controller", "Ts", "Te")
            raise InvalidParameterError(
                f"{n_ts} must be > {n_te} (Assumption 3: T_s > T_e > 0), got Ts={ts!r} s, "
                f"Te={te!r} s; increase {n_ts} or decrease {n_te}"
            )
        xi = _value(cfg, "controller", "xi")
        xi_given = "xi" in cfg["controller"]
        # the paper's own 0.55 (documented in the errata) is not repeated on every replay
        if warn and xi_given and not 0.0 < xi < 1.0 / math.e and xi != 0.55:
            warn_doubtful(
                f"[controller] xi = {xi!r} lies outside (0, 1/e) = (0, 0.3679) required after "
                "eq. 51 (the paper itself uses 0.55); results are computed but not covered "
                "by the paper's proof"
            )
    if "simulation" in cfg:
        sim = cfg["simulation"]
        dt = sim.get("dt", SCHEMA["simulation"]["dt"].default)
        dur = sim.get("duration", SCHEMA["simulation"]["duration"].default)
        if ("dt" in sim or "duration" in sim) and not dt < dur:
            n_dt, n_du = _pair(names, "simulation", "dt", "duration")
            raise InvalidParameterError(
                f"{n_dt} must be < {n_du}, got dt={dt!r} s, duration={dur!r} s; "
                "use a smaller step (e.g. 5e-4 s) or a longer duration"
            )
    if "pso" in cfg:
        wmin, wmax = _value(cfg, "pso", "w_min"), _value(cfg, "pso", "w_max")
        if wmin > wmax:
            n_lo, n_hi = _pair(names, "pso", "w_min", "w_max")
            raise InvalidParameterError(
                f"{n_lo} must be <= {n_hi}, got w_min={wmin!r}, w_max={wmax!r}; swap them"
            )
    if warn and "trajectory" in cfg and (
        "start_deg" in cfg["trajectory"] or "goal_deg" in cfg["trajectory"]
    ):
        if _value(cfg, "trajectory", "start_deg") == _value(cfg, "trajectory", "goal_deg"):
            warn_doubtful("[trajectory] start_deg == goal_deg: the plan does not move")


# ---------------------------------------------------------------------------- resolving
def resolved_config(
    command: str,
    cfg: Mapping[str, Mapping[str, Any]] | None = None,
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
    *,
    names: Mapping[tuple[str, str], str] | None = None,
    source: str = "config",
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
    names : mapping, optional
        ``(section, key) -> spelling`` of the explicit options (``--Te``), used in errors.
    source : str
        How to name ``cfg`` in errors (``"config file 'x.toml'"``).

    The merged result is validated (after merging: ``[controller] Ts = 2.0`` in the file
    and ``--Te 1.5`` are consistent); a key that was set but does not apply to the merged
    selection (``--Ts`` with the finite-time controller) is rejected. Doubtful-setting
    warnings are left to :func:`load_config` and the library constructors.

    Returns
    -------
    dict
        ``{"command": command, section: {key: value, ...}, ...}`` with every key of
        every section of the command that applies to the run (keys whose value is
        ``None``, "not given", are left out), ready for :func:`save_resolved`.
    """
    _check_command(command)
    given = parse_config(dict(cfg or {}), command, source=source, warn=False)
    clean_over = {
        s: {k: v for k, v in (t or {}).items() if v is not None}
        for s, t in (overrides or {}).items()
    }
    clean_over = {s: t for s, t in clean_over.items() if t}
    over = {}
    for section, table in clean_over.items():  # validate each value under the user's name
        reject_unknown([section], COMMAND_SECTIONS[command],
                       context=f"sections of '{command}'")
        reject_unknown(table, command_keys(command, section), context=f"[{section}]")
        over[section] = {k: _command_check(command, section, k, _origin(names, section, k),
                                           SCHEMA[section][k].check(_origin(names, section, k),
                                                                    v))
                         for k, v in table.items()}
    merged: dict[str, dict[str, Any]] = {}
    for layer in (given, over):
        for section, table in layer.items():
            merged.setdefault(section, {}).update(table)
    set_names = {**{(s, k): f"[{s}] {k} in {source}" for s, t in given.items() for k in t},
                 **{(s, k): _origin(names, s, k) for s, t in over.items() for k in t}}
    check_applicable(command, merged, source=source, names=set_names)
    out: dict[str, Any] = {"command": command}
    for section in COMMAND_SECTIONS[command]:
        table = {}
        for k in command_keys(command, section):
            v = merged.get(section, {}).get(k, default_value(command, section, k))
            if v is not None and _applies(command, merged, section, k):
                table[k] = v
        out[section] = table
    validate_config({k: v for k, v in out.items() if k != "command"}, warn=False,
                    names=set_names)
    return out


def config_diff(old: Mapping[str, Any], new: Mapping[str, Any], *, limit: int = 8) -> str:
    """The fields in which two (nested) configurations differ, by dotted path:
    ``"montecarlo.seed: 0 -> 1, plant.K: 120.0 -> 130.0"`` (at most ``limit`` fields, then
    ``"... and N more"``), never two whole dumps."""
    diffs: list[str] = []

    def walk(a: Any, b: Any, path: str) -> None:
        if isinstance(a, Mapping) and isinstance(b, Mapping):
            for k in sorted(set(a) | set(b), key=str):
                sub = f"{path}.{k}" if path else str(k)
                if k not in a:
                    diffs.append(f"{sub}: (absent) -> {_short(b[k])}")
                elif k not in b:
                    diffs.append(f"{sub}: {_short(a[k])} -> (absent)")
                else:
                    walk(a[k], b[k], sub)
        elif a != b:
            diffs.append(f"{path or '(value)'}: {_short(a)} -> {_short(b)}")

    walk(old, new, "")
    more = f" ... and {len(diffs) - limit} more" if len(diffs) > limit else ""
    return ", ".join(diffs[:limit]) + more


def _short(v: Any) -> str:
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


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
            if v is not None:  # "not given" (TOML has no null)
                lines.append(f"{k} = {_toml_value(v)}")
    return "\n".join(lines).lstrip("\n") + "\n"


def save_resolved(out_dir: str | os.PathLike, cfg: Mapping[str, Any]) -> Path:
    """Write ``cfg`` atomically to ``out_dir/resolved_config.toml`` (created if needed).

    The file starts with a comment naming the flexjoint version and the config hash,
    holds no timestamp, and can be passed back with ``--config``.
    """
    from flexjoint._io import refuse_foreign_folder
    from flexjoint._version import __version__

    if isinstance(cfg.get("command"), str) and Path(out_dir).is_dir():  # not a foreign folder
        refuse_foreign_folder(out_dir, cfg["command"], option="the output folder")
    header = (f"flexjoint {__version__} resolved configuration (defaults < config file < "
              f"command line)\nconfig_hash = {config_hash(cfg)}")
    return atomic_write_text(Path(out_dir) / RESOLVED_FILENAME, to_toml(cfg, header=header))


# ---------------------------------------------------------------------------- docs
def _md_cell(text: str) -> str:
    """``text`` safe inside a Markdown table cell (a bare ``|`` would split the cell)."""
    return text.replace("|", "\\|")


def schema_markdown() -> str:
    """The schema as Markdown (the generated part of ``docs/config.md``): the sections each
    command accepts, then one table per section with key, command-line option, default,
    unit and meaning (admissible range included)."""
    lines = ["| command | sections |", "|---|---|"]
    for command, sections in COMMAND_SECTIONS.items():
        lines.append(f"| `{command}` | " + ", ".join(f"[{s}]" for s in sections) + " |")
    lines += ["", "Defaults that differ for one command (everything else has one default "
              "everywhere):", ""]
    for command, table in COMMAND_DEFAULTS.items():
        for (section, key), (value, why) in table.items():
            lines.append(f"- `{command}`: `[{section}] {key} = {_toml_value(value)}` ({why})")
    lines += ["", "Keys that apply only to some selections (set otherwise: an error, never "
              "silently dropped):", ""]
    by_sel: dict[tuple[tuple[str, str], tuple[str, ...]], list[str]] = {}
    for (_section, key), (sel, values) in CONDITIONAL_KEYS.items():
        by_sel.setdefault((sel, values), []).append(f"`{key}`")
    for ((s2, k2), values), keys in by_sel.items():
        lines.append(f"- [{s2}] {k2} = " + " or ".join(f'"{v}"' for v in values) + ": "
                     + ", ".join(keys))
    lines.append("")
    for section, fields in SCHEMA.items():
        cmds = ", ".join(f"`{c}`" for c, s in COMMAND_SECTIONS.items() if section in s)
        lines += [f"### [{section}]", "", f"Used by: {cmds}.", "",
                  "| key | option | default | unit | meaning |", "|---|---|---|---|---|"]
        for key, f in fields.items():
            users = [c for c, secs in COMMAND_SECTIONS.items()
                     if section in secs and key in command_keys(c, section)]
            note = "" if len(users) == len([c for c, secs in COMMAND_SECTIONS.items()
                                            if section in secs]) else (
                " (only " + ", ".join(f"`{c}`" for c in users) + ")")
            default = "(absent)" if f.default is None else f"`{_toml_value(f.default)}`"
            flag = f"`{f.flag}`" if f.flag else "TOML only"
            lines.append(f"| `{key}` | {flag} | {default} | {f.unit or '-'} | "
                         f"{_md_cell(f.doc)}{_range_text(f)}{note} |")
        lines.append("")
    return "\n".join(lines)


def update_config_md(text: str) -> str:
    """``docs/config.md`` with its generated blocks (the vocabulary table of
    :func:`flexjoint.vocabulary.markdown_table`, the schema of :func:`schema_markdown`)
    rewritten: ``python -m flexjoint.config docs/config.md``."""
    for tag, body in (("vocabulary", V.markdown_table()), ("schema", schema_markdown())):
        begin, end = f"<!-- {tag}:begin", f"<!-- {tag}:end"
        head, _, rest = text.partition(begin)
        line, _, rest = rest.partition("\n")
        _, _, tail = rest.partition(end)
        text = f"{head}{begin}{line}\n{body}\n\n{end}{tail}"
    return text


def _range_text(f: ConfigField) -> str:
    """The admissible range of a :func:`_limited` field, for the docs."""
    cells = {n: c.cell_contents for n, c in zip(f.check.__code__.co_freevars,
                                                 f.check.__closure__ or (), strict=False)}
    if {"lo", "hi", "lo_open"} <= set(cells):
        left = "(" if cells["lo_open"] else "["
        return f"; range {left}{cells['lo']:g}, {cells['hi']:g}]"
    return ""


if __name__ == "__main__":   # python -m flexjoint.config docs/config.md
    import sys

    _path = Path(sys.argv[1])
    _path.write_text(update_config_md(_path.read_text(encoding="utf-8")), encoding="utf-8")
