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
           "EXIT_USAGE", "library_solver", "add_concept",
           "add_config_option", "apply_config", "explicit_options",
           "ensure_out_dir", "add_options", "add_budget_options", "check_budget",
           "out_path", "memory_size", "output_file"]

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


def out_path(text: str):
    """argparse type: a non-empty path (``--out ""`` would silently mean the current folder)."""
    from pathlib import Path

    if not text.strip():
        raise argparse.ArgumentTypeError(
            f"expected a folder name, got {text!r}; pass e.g. 'results' ('.' for the current "
            "folder)")
    return Path(text)


def output_file(*suffixes: str):
    """argparse type factory of every output-file option (``--plot``, ``--save``,
    ``--animate``): checked when the command line is read, before anything runs.

    Refuses an empty name (``--plot ""`` would be silently ignored), a name without one of
    ``suffixes`` (``--plot /dev/null``, ``--plot x.txt``), an existing path that is not a
    regular file (a folder, a device), and a folder that cannot be written (read-only, not
    a folder); the nearest existing ancestor is probed by creating and removing a
    temporary file, so the answer is the operating system's, not a guess.
    """
    from pathlib import Path

    shown = " or ".join(", ".join(suffixes).rsplit(", ", 1))

    def convert(text: str):
        if not text.strip():
            raise argparse.ArgumentTypeError(
                f"expected a file name ending in {shown}, got {text!r}")
        p = Path(text)
        if p.suffix.lower() not in suffixes:
            raise argparse.ArgumentTypeError(f"FILE must end in {shown}, got {text!r}")
        if p.exists() and not p.is_file():
            raise argparse.ArgumentTypeError(f"{text!r} exists and is not a regular file")
        folder = p.parent
        while not folder.exists() and folder != folder.parent:
            folder = folder.parent
        if not folder.is_dir():
            raise argparse.ArgumentTypeError(f"{text!r}: {str(folder)!r} is not a folder")
        import tempfile

        try:
            with tempfile.NamedTemporaryFile(dir=folder, prefix=".flexjoint-probe-",
                                             suffix=".tmp"):
                pass
        except OSError as exc:
            raise argparse.ArgumentTypeError(
                f"cannot write into {str(folder)!r} ({exc.strerror or exc}); pass a writable "
                "folder") from None
        return text

    convert.__name__ = "output_file"
    return convert


def positive_float(text: str) -> float:
    """argparse type: a number > 0 (the one range wording: ``must lie in (0, inf)``)."""
    v = finite_float(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must lie in (0, inf), got {text!r}")
    return v


def _ranged(c, kind: str = "float"):
    """argparse type of a number of concept ``c``, checked against its range with the one
    wording (``must lie in [0.001, 10000] s, got '-1'``)."""
    def convert(text: str):
        v = _int_text(text) if kind == "int" else _float_text(text)
        if c.range is not None:
            lo, hi, lo_open, hi_open = c.range
            if v < lo or v > hi or (lo_open and v == lo) or (hi_open and v == hi):
                raise argparse.ArgumentTypeError(f"must lie in {c.range_text()}, got {text!r}")
        return v

    convert.__name__ = c.name
    return convert


def option_type(option: str):
    """argparse type of the vocabulary concept spelled ``option`` (``"--tf"``): a number of
    its kind, checked against its range with the one wording (every element of a list)."""
    from flexjoint.vocabulary import by_option

    c = by_option(option)
    return _ranged(c, "int" if c.kind == "int" else "float")


def _choice_type(values: tuple[str, ...]):
    def convert(text: str) -> str:
        v = text.strip()
        if v not in values:
            from flexjoint.vocabulary import suggest

            hint = suggest(v, values).replace("mean ", "mean '").replace("?", "'?")
            raise argparse.ArgumentTypeError(
                f"invalid choice: {text!r} (choose from {', '.join(values)}){hint}")
        return v

    convert.__name__ = "choice"
    return convert


def add_concept(parser: argparse.ArgumentParser, name: str, *, default: Any = None,
                values: tuple[str, ...] | None = None, help: str | None = None,
                nargs=None, show_default: Any = None, **kwargs) -> argparse.Action:
    """Add the option of vocabulary concept ``name`` (:mod:`flexjoint.vocabulary`): its
    spelling, value spellings (``values``: the subset this command accepts), unit, range and
    help text; ``help``/``default`` override the command's wording and default."""
    from flexjoint.vocabulary import concept

    c = concept(name)
    text = help if help is not None else c.help
    unit = f" [{c.unit}]" if c.unit and c.unit not in text else ""
    shown = show_default if show_default is not None else default
    tail = f" (default {shown})" if shown is not None and "default" not in text else ""
    text = f"{text}{unit}{tail}".replace("%", "%%")
    if c.kind == "flag" or (c.kind == "bool" and default is None):
        return parser.add_argument(c.option, action="store_true", help=text, **kwargs)
    if c.kind == "choice":
        vals = tuple(values or c.values)
        return parser.add_argument(c.option, type=_choice_type(vals), default=default,
                                   metavar="{" + ",".join(vals) + "}", help=text, nargs=nargs,
                                   **kwargs)
    metavar = kwargs.pop("metavar", None) or (
        (c.unit.replace("·", "").replace("²", "2").replace("/", "_PER_").upper() or "X")
        if c.kind in ("float", "list", "int") else "NAME")
    if c.kind == "int":
        metavar = "N" if metavar == "X" else metavar
    typ = kwargs.pop("type", None) or (
        _ranged(c, "int") if c.kind == "int" else
        str if c.kind in ("name", "path") else _ranged(c))
    if c.kind == "list" and nargs is None:
        nargs = "+"
    if c.kind == "bounds":
        nargs, metavar = 2, ("LOW", "HIGH")
    return parser.add_argument(c.option, type=typ, default=default, metavar=metavar,
                               help=text, nargs=nargs, **kwargs)


def library_solver(method: str, sample_time: float) -> str:
    """The :func:`flexjoint.simulate` solver of ``--method`` for the controller's sample time:
    ``rk4``/``rk4-compiled`` integrate the sampled loop (library ``rk4-zoh``,
    ``rk4-zoh-compiled``) when ``--sample-time`` > 0; the adaptive integrators need the
    continuous loop (``--sample-time 0``)."""
    if sample_time and sample_time > 0:
        if method in ("dopri-compiled", "dop853-compiled"):
            raise InvalidParameterError(
                f"--method {method} integrates the continuous loop, but --sample-time is "
                f"{sample_time:g} s; pass --sample-time 0 or --method auto, rk4, rk4-compiled "
                "or scipy")
        return {"rk4": "rk4-zoh", "rk4-compiled": "rk4-zoh-compiled"}.get(method, method)
    return method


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
        help="read options from a TOML file (each option above names its TOML key; schema: "
             "docs/config.md); precedence: explicit option > file > default")
    names = {}
    for action in parser._actions:
        _record_explicit(action)
        if action.option_strings:
            names[action.dest] = max(action.option_strings, key=len)
    parser.set_defaults(**{_EXPLICIT_ATTR: frozenset(), _NAMES_ATTR: names})


def explicit_options(args: argparse.Namespace) -> frozenset[str]:
    """The ``dest`` names set explicitly on the command line (needs :func:`add_config_option`)."""
    return frozenset(getattr(args, _EXPLICIT_ATTR, ()))


# ---------------------------------------------------------------------------- vocabulary
#: namespace attribute: dest -> (section, key) of the options added by :func:`add_options`
_KEYS_ATTR = "_option_keys"
#: namespace attribute: the (section, key) pairs set by the config file or an explicit option
_SET_ATTR = "_set_keys"


def set_keys(args: argparse.Namespace) -> frozenset:
    """``(section, key)`` pairs the run's config file or command line set (after
    :func:`apply_config`); the others took the command's default."""
    return frozenset(getattr(args, _SET_ATTR, ()))


def _int_text(text: str) -> int:
    """argparse type: an integer (short message for long or malformed text)."""
    shown = text if len(text) <= 40 else f"{text[:20]}...({len(text)} characters)"
    try:
        return int(text.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {shown!r}") from None


def _word(text: str) -> str:
    return text.strip().lower()


def _float_text(text: str) -> float:
    if len(text) > 400:
        raise argparse.ArgumentTypeError(
            f"expected a number, got {len(text)} characters; pass a number of sensible size")
    return finite_float(text)


def _field_kind(field) -> str:
    d = field.default
    if isinstance(d, bool) or field.check.__name__ == "_bool":
        return "bool"
    if isinstance(d, int):
        return "int"
    if isinstance(d, str):
        return "choice"
    if isinstance(d, list):
        return "bounds" if d and isinstance(d[0], float) else "list"
    return "float"


def add_options(parser: argparse.ArgumentParser, command: str, keys, *,
                helps: dict[str, str] | None = None) -> None:
    """Add the command-line options of config keys ``keys`` (``"section.key"`` or
    ``("section.key", dest)``): the schema's flag, default and documentation.

    The argparse default is ``None`` ("not given"): :func:`apply_config` fills it from the
    ``--config`` file or the default of ``command`` (:func:`flexjoint.config.default_value`)
    and validates the merged values, so that every command shares one spelling, one value
    spelling and one default per concept.
    """
    from flexjoint.config import COMMAND_VALUES, SCHEMA, default_value

    helps = helps or {}
    table = dict(parser.get_default(_KEYS_ATTR) or {})
    for item in keys:
        dotted, dest = (item, None) if isinstance(item, str) else item
        section, key = dotted.split(".")
        field = SCHEMA[section][key]
        flag = field.flag
        kind = _field_kind(field)
        default = default_value(command, section, key)
        unit = f" [{field.unit}]" if field.unit else ""
        shown = {True: "on", False: "off", None: "not given"}.get(default, default) \
            if kind == "bool" or default is None else default
        text = helps.get(dotted, field.doc)
        text = f"{text}{unit} (default {shown}; TOML [{section}] {key})".replace("%", "%%")
        if kind == "bool":
            negative = flag.startswith("--no-")
            dest = dest or key
            parser.add_argument(flag, dest=dest, action="store_const",
                                         const=not negative, default=None, help=text)
        else:
            dest = dest or flag.lstrip("-").replace("-", "_")
            typ = {"int": _int_text, "choice": _word, "float": _float_text,
                   "bounds": _float_text}.get(kind, str)
            extra = {"nargs": 2} if kind == "bounds" else {}
            choices = COMMAND_VALUES.get((command, section, key)) or _choices_of(field)
            if kind == "choice":
                metavar = "{" + ",".join(choices) + "}" if choices else "NAME"
            elif kind == "bounds":
                metavar = ("LO", "HI")
            else:
                metavar = "N" if kind == "int" else (
                    field.unit.replace("·", "").replace("²", "2").upper() or "X")
            parser.add_argument(flag, dest=dest, type=typ, default=None,
                                         metavar=metavar, help=text, **extra)
        table[dest] = (section, key)
    parser.set_defaults(**{_KEYS_ATTR: table})


def _choices_of(field) -> tuple[str, ...]:
    cells = getattr(field.check, "__closure__", None) or ()
    for c in cells:
        v = c.cell_contents
        if isinstance(v, tuple) and v and all(isinstance(x, str) for x in v):
            return v
    return ()


def apply_config(args: argparse.Namespace, command: str, mapping: dict | None = None) -> dict:
    """Merge defaults < ``--config`` file < explicit command-line options, validate the merged
    result, write it back into ``args`` and return the resolved configuration.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments of a parser prepared with :func:`add_options` and
        :func:`add_config_option`.
    command : str
        Config command name (``flexjoint.config.COMMAND_SECTIONS``).
    mapping : dict, optional
        Extra ``{"section.key": dest}`` or ``{"section.key": (dest, to_cli[, from_cli])}``
        for options not added by :func:`add_options` (older command modules).

    Returns
    -------
    dict
        The resolved configuration, ``flexjoint.config.resolved_config`` (pass it to
        ``flexjoint.config.save_resolved`` next to the results). Every mapped ``dest`` of
        ``args`` holds its resolved value afterwards.

    One precedence rule per key: explicit option > config file > the command's default;
    validation happens after merging (``[controller] Ts = 2.0`` in the file and ``--Te 1.5``
    on the command line are consistent). An explicit option or file key that does not
    apply to the merged selection (``--Ts`` with ``--controller finite-time``) is an error.
    Raises the :mod:`flexjoint.errors` exceptions (exit code 2 in the dispatcher).
    """
    from flexjoint.config import COMMAND_SECTIONS, command_keys, resolved_config

    path = getattr(args, "config", None)
    cfg = load_config_quiet(path, command) if path is not None else {}
    source = f"config file {str(path)!r}" if path is not None else "config"
    given = explicit_options(args)
    names = getattr(args, _NAMES_ATTR, {})
    entries: dict[str, tuple] = {}
    for dest, (section, key) in (getattr(args, _KEYS_ATTR, None) or {}).items():
        entries[f"{section}.{key}"] = (dest, None, None)
    for dotted, target in (mapping or {}).items():
        entries[dotted] = ((target, None, None) if isinstance(target, str)
                           else (tuple(target) + (None, None))[:3])
    for dotted, (dest, _, _) in entries.items():
        section, _, key = dotted.partition(".")
        if (section not in COMMAND_SECTIONS[command] or key not in command_keys(command, section)
                or not hasattr(args, dest)):  # a programming error in the command module: exit 1
            raise RuntimeError(f"apply_config mapping {dotted!r} -> {dest!r} does not match the "
                               f"'{command}' schema or the parser's options")
    overrides: dict[str, dict[str, Any]] = {}
    spelled: dict[tuple[str, str], str] = {}
    keyed = getattr(args, _KEYS_ATTR, None) or {}
    for dotted, (dest, _to_cli, from_cli) in entries.items():
        section, key = dotted.split(".", 1)
        value = getattr(args, dest, None)
        explicit = dest in given or (dest in keyed and value is not None)
        if explicit and value is not None:
            value = list(value) if isinstance(value, tuple) else value
            overrides.setdefault(section, {})[key] = from_cli(value) if from_cli else value
            spelled[(section, key)] = names.get(dest, f"[{section}] {key}")
    resolved = resolved_config(command, cfg, overrides, names=spelled, source=source)
    setattr(args, _SET_ATTR, frozenset((s, k) for s, t in overrides.items() for k in t)
            | frozenset((s, k) for s, t in cfg.items() for k in t))
    for dotted, (dest, to_cli, _) in entries.items():
        section, key = dotted.split(".", 1)
        if key in resolved.get(section, {}):
            value = resolved[section][key]
            if isinstance(value, list) and isinstance(getattr(args, dest, None), tuple):
                value = tuple(value)
            setattr(args, dest, to_cli(value) if to_cli else value)
        elif dest in keyed:
            setattr(args, dest, None)
    return resolved


def load_config_quiet(path, command: str) -> dict:
    """``flexjoint.config.load_config`` (warnings go to the caller's ``warnings`` filters:
    the dispatcher prints them after a successful run, never on an exit-2 error)."""
    from flexjoint.config import load_config

    return load_config(path, command)


# ---------------------------------------------------------------------------- budgets
#: default limits of one run (``--max-steps``, ``--max-memory``; docs/config.md)
DEFAULT_MAX_STEPS = 20_000_000
DEFAULT_MAX_MEMORY_MB = 2048.0


def memory_size(text: str) -> int:
    """argparse type of every ``--max-memory``: a size (``512MB``, ``4GB``; a bare number is
    MB) -> bytes (:func:`flexjoint.studies.budget.parse_bytes`, the one parser)."""
    from flexjoint.studies.budget import parse_bytes

    try:
        return parse_bytes(text, option="size")
    except InvalidParameterError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("size: ").removeprefix(
            "size ")) from None


def add_budget_options(parser: argparse.ArgumentParser, what: str = "integration steps",
                       *, default_memory: str | None = f"{DEFAULT_MAX_MEMORY_MB:g}MB") -> None:
    """``--max-steps N`` and ``--max-memory SIZE``: a run whose estimate exceeds either is
    refused before it starts (exit 2, with the estimate and the option to change)."""
    parser.add_argument("--max-steps", type=_int_text, default=DEFAULT_MAX_STEPS, metavar="N",
                        help=f"refuse runs of more than N {what} (default "
                             f"{DEFAULT_MAX_STEPS:.0e}; not part of the result)")
    parser.add_argument("--max-memory", type=memory_size,
                        default=None if default_memory is None else memory_size(default_memory),
                        metavar="SIZE", help="refuse runs estimated to need more than SIZE "
                        "(512MB, 4GB; a bare number is MB; default "
                        f"{default_memory or 'half of the RAM'}; not part of the result)")


def _fmt_time(s: float) -> str:
    if not math.isfinite(s):
        return "forever"
    for lim, div, u in ((120, 1, "s"), (7200, 60, "min"), (172800, 3600, "h")):
        if s < lim:
            return f"{s / div:.3g} {u}"
    return f"{s / 86400:.3g} days"


def check_budget(args, *, steps: float | None = None, memory_bytes: float | None = None,
                 seconds: float | None = None, fix: str, unit: str = "integration steps",
                 estimate=None) -> None:
    """The one pre-run estimate check of a single run: refuse (exit 2) a run whose estimated
    ``steps`` or memory exceeds ``--max-steps`` / ``--max-memory`` (bytes); the message
    gives the estimate, the limit and what to change. Non-finite or astronomically large
    estimates (``--duration 1e308``) are refused the same way. ``estimate`` (a
    :class:`flexjoint.studies.budget.StudyEstimate`) gives all three at once."""
    from flexjoint.studies.budget import format_bytes

    if estimate is not None:
        steps, memory_bytes = estimate.total_steps, estimate.memory_bytes
        seconds = estimate.time_s

    max_steps = getattr(args, "max_steps", DEFAULT_MAX_STEPS)
    max_mem = getattr(args, "max_memory", None)
    if max_mem is None:
        max_mem = int(DEFAULT_MAX_MEMORY_MB * 2**20)
    require(max_steps >= 1, f"--max-steps must be >= 1, got {max_steps}")
    est = (f"~{float(steps):.3g} {unit}, ~{format_bytes(float(memory_bytes))}, "
           f"~{_fmt_time(float(seconds))}")
    if not steps <= max_steps:
        raise InvalidParameterError(
            f"the run is too long: {est} (limit --max-steps {max_steps}); {fix}, or raise "
            "--max-steps")
    if not memory_bytes <= max_mem:
        raise InvalidParameterError(
            f"the run needs too much memory: {est} (limit --max-memory "
            f"{format_bytes(max_mem)}); {fix}, or raise --max-memory")


def check_out_name(path, option: str = "--out"):
    """The checks of :func:`ensure_out_dir` that touch nothing (an empty name, an existing
    file): a command runs them before anything slow (e.g. its compile notice)."""
    from pathlib import Path

    if str(path).strip() == "":
        raise InvalidParameterError(
            f"{option} needs a folder name, got {str(path)!r}; pass e.g. {option} results "
            "(use '.' for the current folder)")
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise InvalidParameterError(
            f"{option} {str(out)!r} exists and is not a folder; pass a folder path")
    return out


def ensure_out_dir(path, option: str = "--out"):
    """Create the output folder ``path`` (with parents) or raise a one-line input error.

    A path that is an existing file, lies under a file, or cannot be created
    (permissions, read-only file system) is the user's input problem: it raises
    :class:`~flexjoint.errors.InvalidParameterError` (exit code 2), never a raw ``OSError``.
    Returns the folder as a :class:`pathlib.Path`.
    """
    out = check_out_name(path, option)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InvalidParameterError(
            f"{option} {str(out)!r} cannot be created ({exc.strerror or exc}); pass a "
            "writable folder path") from None
    return out
