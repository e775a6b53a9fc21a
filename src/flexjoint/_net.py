"""Network addresses given on the command line: one validator for every option that names one.

* :func:`parse_scheduler_address` -- a Dask scheduler (``--scheduler``): ``tcp://HOST:PORT``
  or ``HOST:PORT`` (IPv6 as ``[::1]:8786``); another scheme (``tls://``, ``inproc://``,
  ``http://`` ...), a missing or impossible port, an empty or unresolvable host is refused
  before anything connects (:class:`AddressError`, an ``InvalidParameterError``: exit 2,
  one line naming the problem).
* :func:`probe_tcp` -- a short TCP connect (default :data:`DEFAULT_CONNECT_TIMEOUT_S`) that
  names what happened (refused, timed out, unreachable) instead of waiting for a library's
  long default.
* :func:`listen_address` -- where a server (``flexjoint app --host``) will really listen:
  the resolved address, whether it is loopback, and the URL to print.

Standard library only (a foundation module).
"""

from __future__ import annotations

import ipaddress
import math
import socket
from dataclasses import dataclass

from flexjoint.errors import InvalidParameterError

__all__ = ["AddressError", "SchedulerAddress", "parse_scheduler_address", "probe_tcp",
           "ListenAddress", "listen_address", "check_timeout", "DEFAULT_CONNECT_TIMEOUT_S",
           "is_loopback"]

#: default connect timeout of ``--scheduler`` [s] (``--connect-timeout``)
DEFAULT_CONNECT_TIMEOUT_S = 5.0
_SCHEMES_REFUSED = {
    "tls": "needs certificates that flexjoint does not configure; use a tcp:// scheduler "
           "(e.g. through an SSH tunnel)",
    "inproc": "only exists inside one Python process; start a scheduler (dask scheduler) "
              "and pass its tcp://HOST:PORT",
    "http": "is the dashboard's scheme, not the scheduler's; pass tcp://HOST:8786",
    "https": "is the dashboard's scheme, not the scheduler's; pass tcp://HOST:8786",
    "ws": "(websocket comms) is not supported; pass tcp://HOST:PORT",
    "wss": "(websocket comms) is not supported; pass tcp://HOST:PORT",
    "ucx": "needs UCX, which flexjoint does not configure; pass tcp://HOST:PORT",
}


class AddressError(InvalidParameterError):
    """A network address given by the user is malformed, impossible or unreachable."""


@dataclass(frozen=True)
class SchedulerAddress:
    host: str
    port: int

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"tcp://{host}:{self.port}"


def _shown(text: str) -> str:
    return repr(text if len(text) <= 80 else text[:60] + "...")


def check_timeout(value, option: str = "--connect-timeout") -> float:
    """A connect timeout in seconds: finite, > 0 and at most an hour."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise AddressError(f"{option} must be a number of seconds, got {value!r}") from None
    if not (math.isfinite(v) and 0 < v <= 3600):
        raise AddressError(f"{option} must lie in (0, 3600] s, got {value!r}")
    return v


def _port(text: str, where: str, option: str) -> int:
    if not text:
        raise AddressError(f"{option} {where} has no port; pass tcp://HOST:PORT (the "
                           "scheduler's default port is 8786)")
    if not text.isdigit() or len(text) > 5 or not 1 <= int(text) <= 65535:
        raise AddressError(f"{option} {where}: port {text!r} is not a TCP port (1..65535)")
    return int(text)


def _resolve(host: str, port: int, option: str, where: str) -> list[tuple]:
    try:
        return socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError) as exc:
        reason = getattr(exc, "strerror", None) or str(exc)
        raise AddressError(f"{option} {where}: host {host!r} cannot be resolved ({reason}); "
                           "check the name or pass an IP address") from None


def parse_scheduler_address(text, option: str = "--scheduler", *,
                            resolve: bool = True) -> SchedulerAddress:
    """Validate a Dask scheduler address without connecting.

    Accepts ``tcp://HOST:PORT``, ``HOST:PORT`` and ``[IPv6]:PORT``; raises
    :class:`AddressError` (one line naming the problem and the fix) otherwise. With
    ``resolve`` the host name must resolve.
    """
    if not isinstance(text, str):
        raise AddressError(f"{option} must be an address like tcp://HOST:8786, got {text!r}")
    raw = text.strip()
    where = _shown(text)
    if not raw:
        raise AddressError(f"{option} needs an address like tcp://HOST:8786, got {where}")
    rest = raw
    if "://" in raw:
        scheme, rest = raw.split("://", 1)
        scheme = scheme.lower()
        if scheme in _SCHEMES_REFUSED:
            raise AddressError(f"{option} {where}: the scheme {scheme}:// "
                               f"{_SCHEMES_REFUSED[scheme]}")
        if scheme != "tcp":
            raise AddressError(f"{option} {where}: unknown scheme {scheme!r}; pass "
                               "tcp://HOST:PORT")
    if "/" in rest or "?" in rest or "#" in rest or "@" in rest or any(c.isspace()
                                                                      for c in rest):
        raise AddressError(f"{option} {where}: expected tcp://HOST:PORT with no path, user "
                           "or spaces")
    if rest.startswith("["):
        end = rest.find("]")
        if end < 0:
            raise AddressError(f"{option} {where}: unclosed '[' of an IPv6 address")
        host, tail = rest[1:end], rest[end + 1:]
        if tail and not tail.startswith(":"):
            raise AddressError(f"{option} {where}: expected [IPv6]:PORT")
        port_text = tail[1:]
    elif rest.count(":") > 1:
        raise AddressError(f"{option} {where}: write an IPv6 address in brackets, "
                           "tcp://[::1]:8786")
    else:
        host, _, port_text = rest.partition(":")
    if not host:
        raise AddressError(f"{option} {where} has no host; pass tcp://HOST:PORT")
    port = _port(port_text, where, option)
    if resolve:
        _resolve(host, port, option, where)
    return SchedulerAddress(host, port)


def probe_tcp(address: SchedulerAddress, timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S,
              option: str = "--scheduler") -> None:
    """Open (and close) a TCP connection to ``address`` within ``timeout_s``; raise
    :class:`AddressError` naming what happened (refused, timed out, unreachable)."""
    where = _shown(address.url)
    try:
        with socket.create_connection((address.host, address.port), timeout=timeout_s):
            pass
    except TimeoutError:
        raise AddressError(
            f"{option} {where}: no answer within {timeout_s:g} s (--connect-timeout); check "
            "the address and that the scheduler runs and is reachable") from None
    except ConnectionRefusedError:
        raise AddressError(
            f"{option} {where}: connection refused (nothing listens on port "
            f"{address.port}); start the scheduler or check the port") from None
    except OSError as exc:
        raise AddressError(f"{option} {where}: cannot connect ({exc.strerror or exc}); "
                           "check the address") from None


def is_loopback(host: str) -> bool:
    try:
        return ipaddress.ip_address(host.split("%", 1)[0]).is_loopback
    except ValueError:
        return host.lower() == "localhost"


@dataclass(frozen=True)
class ListenAddress:
    """Where a server bound to ``host`` listens (see :func:`listen_address`)."""

    host: str
    family: int
    sockaddr: tuple
    loopback: bool
    all_interfaces: bool

    def url(self, port: int) -> str:
        h = self.sockaddr[0]
        h = f"[{h}]" if ":" in h else h
        return f"http://{h}:{port}/"


def listen_address(host, option: str = "--host") -> ListenAddress:
    """Validate the address a server is to listen on (resolved once, first result)."""
    if not isinstance(host, str) or not host.strip():
        raise AddressError(f"{option} needs an address to listen on, got {host!r}; pass "
                           "127.0.0.1 (this machine only) or 0.0.0.0 (every interface)")
    host = host.strip()
    infos = _resolve(host, 0, option, _shown(host))
    family, _, _, _, sockaddr = infos[0]
    addr = sockaddr[0]
    every = addr in ("0.0.0.0", "::")
    return ListenAddress(host, family, tuple(sockaddr), is_loopback(addr) and not every,
                         every)
