"""Shared CLI plumbing: degree conversion, JSON output, error-to-exit-code mapping."""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from .._io import json_default
from ..errors import InvalidParameterError

__all__ = ["deg", "emit_json", "finite_float", "positive_float", "EXIT_OK", "EXIT_FAILURE",
           "EXIT_USAGE"]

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
