"""``flexjoint`` command-line interface: a thin layer over the public library.

Exit codes: 0 success, 2 invalid input (one line on stderr), 1 internal failure
(traceback only with ``--debug``). Each subcommand lives in its own module of this
package and exposes ``register(subparsers)``; the handler it sets returns an exit code.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import traceback

from flexjoint.cli._common import EXIT_FAILURE, EXIT_OK, EXIT_USAGE
from flexjoint.errors import FlexjointError

__all__ = ["main", "build_parser"]

#: subcommand modules, in help order
_COMMAND_MODULES = ("reproduce", "vibration", "track", "compare", "montecarlo", "sweep", "arm",
                    "app", "export", "digital")


class _Parser(argparse.ArgumentParser):
    """One-line errors prefixed with the (sub)command (``flexjoint arm track: error: ...``);
    no abbreviated options (one spelling per concept, :mod:`flexjoint.vocabulary`); an
    unknown option names the closest one."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def error(self, message):  # one line, exit 2
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")

    def parse_args(self, args=None, namespace=None):
        ns, extras = self.parse_known_args(args, namespace)
        if extras:
            parser = _deepest(self, ns)
            parser.error(_unrecognized(parser, extras))
        return ns

    def parse_known_args(self, args=None, namespace=None):
        # an option shown as required that a --config file may give instead (arm --goal)
        relaxed = self._defaults.get("_required_unless_config", ())
        if relaxed and args is not None and any(
                a == "--config" or str(a).startswith("--config=") for a in args):
            for action in relaxed:
                action.required = False
            try:
                return self._parse_relaxed(args, namespace)
            finally:
                for action in relaxed:
                    action.required = True
        return self._parse_relaxed(args, namespace)

    def _parse_relaxed(self, args, namespace):
        ns, extras = super().parse_known_args(args, namespace)
        # argparse turns '--opt=--' into an empty list for a single-valued option instead of
        # rejecting it; catch that here so no handler ever sees a list where a number belongs
        for action in self._actions:
            if (action.option_strings and action.nargs is None and action.type is not None
                    and isinstance(getattr(ns, action.dest, None), list)):
                self.error(f"argument {'/'.join(action.option_strings)}: expected one value, "
                           "got '--'")
        return ns, extras


def _deepest(parser: argparse.ArgumentParser, ns) -> argparse.ArgumentParser:
    """The (sub)parser that read the command line of ``ns`` (``arm track``'s for
    ``flexjoint arm track ...``)."""
    while True:
        sub = next((a for a in parser._actions if isinstance(a, argparse._SubParsersAction)),
                   None)
        name = getattr(ns, sub.dest, None) if sub is not None else None
        if name is None or name not in sub.choices:
            return parser
        parser = sub.choices[name]


def _unrecognized(parser: argparse.ArgumentParser, extras: list[str]) -> str:
    """``unrecognized arguments: --duraton 5; did you mean --duration?``"""
    from flexjoint.vocabulary import FORMER, suggest

    options = [o for a in parser._actions for o in a.option_strings]
    hint = ""
    for word in extras:
        if word.startswith("--"):
            flag = word.split("=", 1)[0]
            new = FORMER.get(flag)
            hint = f"; did you mean {new}?" if new in options else suggest(flag, options)
            if hint:
                break
    return f"unrecognized arguments: {' '.join(extras)}{hint}"


def command_name(args) -> str:
    """``track``, ``arm track``: how errors of this run name their command."""
    name = getattr(args, "command", None) or ""
    sub = getattr(args, "arm_command", None)
    return f"{name} {sub}" if sub else name


def build_parser() -> argparse.ArgumentParser:
    from flexjoint._version import __version__

    parser = _Parser(prog="flexjoint", description=(
        "Vibration-free motion planning and robust tracking control of flexible-joint "
        "manipulators. Angles on the command line are in degrees."))
    parser.add_argument("--version", action="version", version=f"flexjoint {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="show a traceback on internal errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in _COMMAND_MODULES:
        try:
            mod = importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as exc:  # command not built yet in this checkout
            if exc.name == f"{__name__}.{name}":
                continue
            raise
        mod.register(sub)
    return parser


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _flush_notes(command: str, args, caught) -> None:
    """Warnings of a finished run, one stderr line each (never after an exit-2 error: a
    usage error is exactly one line)."""
    seen = set()
    for w in caught:
        text = _one_line(w.message)
        if text in seen:
            continue
        seen.add(text)
        kind = "note" if issubclass(w.category, (DeprecationWarning, FutureWarning)) else \
            "warning"
        print(f"flexjoint {command}: {kind}: {text}", file=sys.stderr)


def _no_space(exc: OSError) -> bool:
    import errno

    return getattr(exc, "errno", None) in (errno.ENOSPC, getattr(errno, "EDQUOT", -1))


def main(argv: list[str] | None = None) -> int:
    import warnings

    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "handler", None):
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        code = _dispatch(args, process=argv is None)
    if code == EXIT_INTERRUPTED and argv is None:
        _leave_interrupted()
    if code != EXIT_USAGE:
        _flush_notes(command_name(args), args, caught)
    return code


#: exit code after Ctrl-C (128 + SIGINT)
EXIT_INTERRUPTED = 130


def _leave_interrupted() -> None:  # pragma: no cover - exercised in a subprocess
    """End the process after Ctrl-C without interpreter finalization: the run's own cleanup
    (folder locks, staging folders, clusters) already ran while the interrupt unwound; what
    remains are compiled-kernel or pool threads that may still be inside native code, and
    finalizing the interpreter under them is what crashed ("Fatal Python error:
    PyThreadState_Get") or re-raised the signal (rc -2)."""
    import os

    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(EXIT_INTERRUPTED)


#: set by the process's SIGINT handler (:func:`_on_sigint`): an interrupt that surfaces as
#: another exception (numba turns a KeyboardInterrupt inside a compile into a RuntimeError)
#: is still reported as interrupted
_SIGINT_SEEN = False


def _on_sigint(signum, frame):  # pragma: no cover - exercised in a subprocess
    global _SIGINT_SEEN
    _SIGINT_SEEN = True
    code = getattr(frame, "f_code", None)
    if code is not None and "llvmlite" in code.co_filename:
        # inside a ctypes callback of the JIT (a kernel being compiled), which swallows the
        # exception: deliver the interrupt again in a moment, once Python code runs
        import _thread
        import threading

        threading.Timer(0.05, _thread.interrupt_main).start()
        return
    raise KeyboardInterrupt


def _dispatch(args, process: bool = False) -> int:
    cmd = command_name(args)
    if process:
        import signal

        signal.signal(signal.SIGINT, _on_sigint)
    try:
        return int(args.handler(args) or EXIT_OK)
    except FlexjointError as exc:
        if isinstance(exc, (ValueError, TypeError)):
            print(f"flexjoint {cmd}: error: {_one_line(exc)}", file=sys.stderr)
            return EXIT_USAGE
        print(f"flexjoint {cmd}: failed: {_one_line(exc)}", file=sys.stderr)
        if args.debug:
            traceback.print_exc()
        return EXIT_FAILURE
    except KeyboardInterrupt:
        if process:   # a second Ctrl-C must not interrupt the orderly exit
            import signal

            signal.signal(signal.SIGINT, signal.SIG_IGN)
        print(f"flexjoint {cmd}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # the reader went away (`flexjoint ... | head`): stop quietly, as Unix tools do
        import os

        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())       # no second error when Python flushes
        return 128 + 13                             # 141: terminated by SIGPIPE
    except MemoryError:
        print(f"flexjoint {cmd}: error: out of memory; reduce the run's size "
              "(--duration, --samples, --particles) or lower --max-memory so that the "
              "estimate refuses it up front", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:
        target = exc.filename2 if isinstance(exc, IsADirectoryError) and exc.filename2 else (
            exc.filename)
        if _no_space(exc):
            where = f"writing {str(target)!r}" if target is not None else "writing the results"
            print(f"flexjoint {cmd}: error: no space left on device while {where}; "
                  "free disk space or choose another output folder", file=sys.stderr)
            return EXIT_USAGE
        if exc.filename is None:  # not about a path the user gave: an internal failure
            print(f"flexjoint {cmd}: internal error: {type(exc).__name__}: "
                  f"{_one_line(exc)} (re-run with --debug for a traceback)", file=sys.stderr)
            if args.debug:
                traceback.print_exc()
            return EXIT_FAILURE
        print(f"flexjoint {cmd}: error: cannot write or read {str(target)!r}: "
              f"{exc.strerror or exc}; check the path and its permissions", file=sys.stderr)
        if args.debug:
            traceback.print_exc()
        return EXIT_USAGE
    except Exception as exc:  # noqa: BLE001 - last-resort boundary
        if _SIGINT_SEEN:        # the interrupt, wrapped by a library on its way up
            if process:
                import signal

                signal.signal(signal.SIGINT, signal.SIG_IGN)
            print(f"flexjoint {cmd}: interrupted", file=sys.stderr)
            return EXIT_INTERRUPTED
        print(f"flexjoint {cmd}: internal error: {type(exc).__name__}: "
              f"{_one_line(exc)} (re-run with --debug for a traceback)", file=sys.stderr)
        if args.debug:
            traceback.print_exc()
        return EXIT_FAILURE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
