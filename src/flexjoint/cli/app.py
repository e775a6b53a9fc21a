"""``flexjoint app``: serve the interactive Panel app (:mod:`flexjoint.app`) on localhost."""

from __future__ import annotations

import socket
import sys

from flexjoint.cli._common import EXIT_OK, EXIT_USAGE
from flexjoint.errors import InvalidParameterError

__all__ = ["register"]


def _port(text: str) -> int:
    import argparse

    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer port, got {text!r}") from None
    if not 0 <= v <= 65535:
        raise argparse.ArgumentTypeError(
            f"port must be in 0..65535 (0 = pick a free one), got {v}")
    return v


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "app",
        help="interactive browser app: tune plan, controller, plant and disturbance",
        description=(
            "Serve the interactive flexjoint app (Panel/HoloViz) and open it in the browser: "
            "choose the plan (HOTP, quintic, cubic, flatness, ZV/ZVD/EI shaped), the "
            "controller and its gains, the plant (± mismatch), a disturbance and the initial "
            "condition, and see the joint respond with the same numbers as 'flexjoint track'. "
            "Listens on 127.0.0.1 by default (a non-loopback --host prints a warning); stop "
            "with Ctrl-C. Needs "
            "'pip install \"flexjoint[app]\"'."),
    )
    p.add_argument("--port", type=_port, default=5006, metavar="P",
                   help="TCP port (default 5006; 0 = a free port)")
    p.add_argument("--host", default="127.0.0.1", metavar="HOST",
                   help="address to listen on (default 127.0.0.1, this machine only)")
    p.add_argument("--no-browser", action="store_true",
                   help="do not open a browser window (print the URL only)")
    p.set_defaults(handler=_app)


#: ports Chromium and Firefox refuse to open (ERR_UNSAFE_PORT; Chromium's
#: net/base/port_util.cc, Firefox's network.security.ports list)
UNSAFE_BROWSER_PORTS = frozenset((
    1, 7, 9, 11, 13, 15, 17, 19, 20, 21, 22, 23, 25, 37, 42, 43, 53, 69, 77, 79, 87, 95,
    101, 102, 103, 104, 109, 110, 111, 113, 115, 117, 119, 123, 135, 137, 139, 143, 161,
    179, 389, 427, 465, 512, 513, 514, 515, 526, 530, 531, 532, 540, 548, 554, 556, 563,
    587, 601, 636, 989, 990, 993, 995, 1719, 1720, 1723, 2049, 3659, 4045, 4190, 5060,
    5061, 6000, 6566, 6665, 6666, 6667, 6668, 6669, 6679, 6697, 10080))


def _free_port(where) -> int:
    with socket.socket(where.family, socket.SOCK_STREAM) as s:
        s.bind(where.sockaddr[:2] if where.family == socket.AF_INET else where.sockaddr)
        return int(s.getsockname()[1])


def _check_bind(where, port: int) -> None:
    addr = (where.sockaddr[0], port) + tuple(where.sockaddr[2:])
    with socket.socket(where.family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(addr)
        except OSError as exc:
            raise InvalidParameterError(
                f"cannot listen on {where.host}:{port} ({exc.strerror}); pass another --port "
                "(0 picks a free one) or --host 127.0.0.1") from None


def listening_lines(where, port: int) -> list[tuple[str, str]]:
    """What ``app`` prints before serving: ``(kind, text)`` with kind "info" or "warning"."""
    url = where.url(port)
    if where.all_interfaces:
        lines = [("info", f"serving on {url} (every interface of this machine; here: "
                          f"http://{'[::1]' if ':' in where.sockaddr[0] else '127.0.0.1'}"
                          f":{port}/) (Ctrl-C to stop)")]
    else:
        lines = [("info", f"serving on {url} (Ctrl-C to stop)")]
    if not where.loopback:
        lines.append(("warning", f"--host {where.host} is not a loopback address: anyone who "
                                 f"can reach this machine on port {port} can use the app (no "
                                 "login); use --host 127.0.0.1 to keep it local"))
    return lines


def _app(args) -> int:
    from flexjoint._net import listen_address

    where = listen_address(args.host)       # before anything binds: one line, exit 2
    from flexjoint.app import MissingDependencyError, serve

    try:
        import panel  # noqa: F401
    except ImportError:
        print('flexjoint app: error: the app needs Panel, which is not installed; install it '
              'with: pip install "flexjoint[app]"', file=sys.stderr)
        return EXIT_USAGE
    port = args.port or _free_port(where)
    _check_bind(where, port)
    for kind, text in listening_lines(where, port):
        if kind == "info":
            print(f"flexjoint app: {text}", flush=True)
        else:
            print(f"flexjoint app: {kind}: {text}", file=sys.stderr, flush=True)
    if port in UNSAFE_BROWSER_PORTS:
        print(f"flexjoint app: warning: browsers refuse to open port {port} "
              "(ERR_UNSAFE_PORT); serving anyway, but pass another --port (e.g. 5006) to "
              "use it from a browser", file=sys.stderr, flush=True)
    try:
        serve(port=port, host=where.sockaddr[0], show=not args.no_browser)
    except MissingDependencyError as exc:
        print(f"flexjoint app: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    return EXIT_OK
