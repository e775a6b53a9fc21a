"""Shared CLI plumbing: degree conversion, JSON output, error-to-exit-code mapping."""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from flexjoint._io import json_default
from flexjoint.errors import InvalidParameterError

__all__ = ["deg", "emit_json", "finite_float", "positive_float", "EXIT_OK", "EXIT_FAILURE",
           "EXIT_USAGE", "add_config_option", "apply_config", "explicit_options",
           "ensure_out_dir"]

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_USAGE = 2


def deg(x: float) -> float:
    """Degrees (CLI edge) to radians (library)."""
    return math.radians(x)


def finite_float(text: str) -> float:
    """argparse type: a finite float."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v


def positive_float(text: str) -> float:
    v = finite_float(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return v


def emit_json(obj: Any, stream=None) -> None:
    stream = stream or sys.stdout
    stream.write(json.dumps(obj, indent=2, sort_keys=True, default=json_default) + "\n")


def require(cond: bool, message: str) -> None:
    if not cond:
        raise InvalidParameterError(message)


# ---------------------------------------------------------------------------- --config
#: namespace attribute listing the dests the user set explicitly on the command line
_EXPLICIT_ATTR = "_explicit_options"
_RECORDING_CLASSES: dict[type, type] = {}
#: namespace attribute mapping dest -> option string (for error messages)
_NAMES_ATTR = "_option_names"


class _RecordingMixin:
    """Action mixin: remember that this option was given on the command line."""

    def __call__(self, parser, namespace, values, option_string=None):
        super().__call__(parser, namespace, values, option_string)
        given = set(getattr(namespace, _EXPLICIT_ATTR, ()))
        given.add(self.dest)
        setattr(namespace, _EXPLICIT_ATTR, given)


def _record_explicit(action: argparse.Action) -> None:
    cls = type(action)
    if issubclass(cls, (_RecordingMixin, argparse._HelpAction, argparse._VersionAction,
                        argparse._SubParsersAction)):
        return
    if cls not in _RECORDING_CLASSES:
        _RECORDING_CLASSES[cls] = type(f"_Recording{cls.__name__}", (_RecordingMixin, cls), {})
    action.__class__ = _RECORDING_CLASSES[cls]


def add_config_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--config FILE.toml`` to a subcommand parser.

    Call it **after** adding the command's other options: it also makes the parser
    record which options the user gave explicitly (see :func:`explicit_options`), so
    that :func:`apply_config` lets explicit options win over the file.
    """
    parser.add_argument(
        "--config", metavar="FILE.toml", default=None,
        help="read options from a TOML file (schema: docs/config.md); explicit command-line "
             "options take precedence")
    names = {}
    for action in parser._actions:
        _record_explicit(action)
        if action.option_strings:
            names[action.dest] = max(action.option_strings, key=len)
    parser.set_defaults(**{_EXPLICIT_ATTR: frozenset(), _NAMES_ATTR: names})


def explicit_options(args: argparse.Namespace) -> frozenset[str]:
    """The ``dest`` names set explicitly on the command line (needs :func:`add_config_option`)."""
    return frozenset(getattr(args, _EXPLICIT_ATTR, ()))


def _load_reporting_doubts(path, command: str) -> dict:
    """``load_config`` with each DoubtfulSettingWarning shown as one stderr line."""
    import warnings

    from flexjoint.config import load_config
    from flexjoint.errors import DoubtfulSettingWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cfg = load_config(path, command)
    for w in caught:
        if issubclass(w.category, DoubtfulSettingWarning):
            print(f"flexjoint {command}: warning: {w.message}", file=sys.stderr)
        else:  # pragma: no cover - re-emit anything else under the caller's filters
            warnings.warn(w.message, w.category, stacklevel=3)
    return cfg


def apply_config(args: argparse.Namespace, command: str, mapping: dict) -> dict:
    """Merge ``--config`` values into ``args`` under the explicit command-line options.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments of a parser prepared with :func:`add_config_option`.
    command : str
        Config command name (``flexjoint.config.COMMAND_SECTIONS``).
    mapping : dict
        ``{"section.key": dest}`` or ``{"section.key": (dest, to_cli[, from_cli])}`` where
        ``to_cli`` converts the config value to the option's value and ``from_cli`` back
        (units are the same on both sides: degrees for ``*_deg`` keys).

    Returns
    -------
    dict
        The resolved configuration (defaults < file < command line), with the values
        actually in ``args`` for every mapped key; pass it to
        ``flexjoint.config.save_resolved`` next to the results. Keys with no CLI option
        keep their file/default value: read them from this dict.

    Precedence per mapped key: explicit option > config file > the option's default.
    A value is written into ``args`` only when the file sets it and the user did not
    give the option. Raises the :mod:`flexjoint.errors` exceptions of
    ``flexjoint.config.load_config`` (exit code 2 in the dispatcher).
    """
    from flexjoint.config import resolved_config

    path = getattr(args, "config", None)
    cfg = _load_reporting_doubts(path, command) if path is not None else {}
    given = explicit_options(args)
    names = getattr(args, _NAMES_ATTR, {})
    overrides: dict[str, dict[str, Any]] = {}
    from flexjoint.config import COMMAND_SECTIONS, SCHEMA, command_keys

    for dotted, target in mapping.items():
        section, _, key = dotted.partition(".")
        dest = target if isinstance(target, str) else target[0]
        if (section not in COMMAND_SECTIONS[command] or key not in command_keys(command, section)
                or not hasattr(args, dest)):  # a programming error in the command module: exit 1
            raise RuntimeError(f"apply_config mapping {dotted!r} -> {dest!r} does not match the "
                               f"'{command}' schema or the parser's options")
    for dotted, target in mapping.items():
        section, key = dotted.split(".", 1)
        dest, to_cli, from_cli = (
            (target, None, None) if isinstance(target, str) else (tuple(target) + (None,))[:3]
        )
        if dest not in given and key in cfg.get(section, {}):
            value = cfg[section][key]
            setattr(args, dest, to_cli(value) if to_cli else value)
        value = getattr(args, dest, None)
        if value is not None:
            value = from_cli(value) if from_cli else value
            if dest in given:  # an explicit option: name it as the user typed it
                SCHEMA[section][key].check(names.get(dest, f"[{section}] {key}"), value)
            overrides.setdefault(section, {})[key] = value
    return resolved_config(command, cfg, overrides)


def ensure_out_dir(path, option: str = "--out"):
    """Create the output folder ``path`` (with parents) or raise a one-line input error.

    A path that is an existing file, lies under a file, or cannot be created
    (permissions, read-only file system) is the user's input problem: it raises
    :class:`~flexjoint.errors.InvalidParameterError` (exit code 2), never a raw ``OSError``.
    Returns the folder as a :class:`pathlib.Path`.
    """
    from pathlib import Path

    out = Path(path)
    if out.exists() and not out.is_dir():
        raise InvalidParameterError(
            f"{option} {str(out)!r} exists and is not a folder; pass a folder path")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InvalidParameterError(
            f"{option} {str(out)!r} cannot be created ({exc.strerror or exc}); pass a "
            "writable folder path") from None
    return out
