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
_COMMAND_MODULES = ("reproduce", "vibration", "track", "compare", "montecarlo", "sweep")


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")

    def parse_known_args(self, args=None, namespace=None):
        ns, extras = super().parse_known_args(args, namespace)
        # argparse turns '--opt=--' into an empty list for a single-valued option instead of
        # rejecting it; catch that here so no handler ever sees a list where a number belongs
        for action in self._actions:
            if (action.option_strings and action.nargs is None and action.type is not None
                    and isinstance(getattr(ns, action.dest, None), list)):
                self.error(f"argument {'/'.join(action.option_strings)}: expected one value, "
                           "got '--'")
        return ns, extras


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


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "handler", None):
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        return int(args.handler(args) or EXIT_OK)
    except FlexjointError as exc:
        if isinstance(exc, (ValueError, TypeError)):
            print(f"flexjoint {args.command}: error: {exc}", file=sys.stderr)
            return EXIT_USAGE
        print(f"flexjoint {args.command}: failed: {exc}", file=sys.stderr)
        if args.debug:
            traceback.print_exc()
        return EXIT_FAILURE
    except KeyboardInterrupt:
        print(f"flexjoint {args.command}: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:
        if exc.filename is None:  # not about a path the user gave: an internal failure
            print(f"flexjoint {args.command}: internal error: {type(exc).__name__}: {exc} "
                  "(re-run with --debug for a traceback)", file=sys.stderr)
            if args.debug:
                traceback.print_exc()
            return EXIT_FAILURE
        target = exc.filename2 if isinstance(exc, IsADirectoryError) and exc.filename2 else (
            exc.filename)
        print(f"flexjoint {args.command}: error: cannot write or read {str(target)!r}: "
              f"{exc.strerror or exc}; check the path and its permissions", file=sys.stderr)
        if args.debug:
            traceback.print_exc()
        return EXIT_USAGE
    except Exception as exc:  # noqa: BLE001 - last-resort boundary
        print(f"flexjoint {args.command}: internal error: {type(exc).__name__}: {exc} "
              "(re-run with --debug for a traceback)", file=sys.stderr)
        if args.debug:
            traceback.print_exc()
        return EXIT_FAILURE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
