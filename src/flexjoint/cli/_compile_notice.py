"""The one "compiling kernels" line of a command whose kernels are not cached yet."""

from __future__ import annotations

import sys

__all__ = ["compile_notice"]


def compile_notice(command: str, path: str | None = None, *, quiet: bool = False) -> float:
    """Say once on stderr that ``command`` will compile its kernels first; return the
    estimated compile seconds (0.0 when they are cached or unknown) for its time estimate.

    ``path`` is the key of :data:`flexjoint._compiled.cache.PATH_KERNELS` (default:
    ``command``). Nothing is compiled here, and an unknown cache state says nothing.
    """
    from flexjoint._compiled.cache import path_cold_estimate

    seconds = path_cold_estimate(path or command)
    if seconds > 0.0 and not quiet:
        print(f"flexjoint {command}: compiling kernels (first use on this machine, about "
              f"{max(1.0, seconds):.0f} s)…", file=sys.stderr, flush=True)
    return seconds
