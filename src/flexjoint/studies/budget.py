"""Resource estimates before a study starts, and the refusal beyond a budget.

A study's cost is known from its options before anything runs: the integration steps
(``runs × steps per run``), the peak memory (per process: the interpreter with numpy/numba,
one chunk's kernel buffers ``chunk × N × 9 × 8`` bytes, plus the columns kept for the
summary, ``samples × 8`` bytes each) and the time (steps × a per-step cost measured on the
compiled RK4 kernel, divided by the cores used). :func:`check_budget` refuses a study
whose estimate exceeds ``max_memory`` (default: half the machine's RAM) or ``max_steps``
with :class:`BudgetExceededError` (an ``InvalidParameterError``: exit 2 in the CLI), naming
the estimate and the options to change.

The time estimate is indicative (within about a factor 2 on an idle machine); the
memory estimate is an upper bound of what the study allocates.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass

from flexjoint.errors import InvalidParameterError

__all__ = [
    "StudyEstimate",
    "BudgetExceededError",
    "estimate_study",
    "estimate_runs",
    "arm_step_cost_s",
    "check_budget",
    "machine_memory",
    "parse_bytes",
    "format_bytes",
    "MAX_BYTES",
    "DEFAULT_MAX_STEPS",
    "PROCESS_BASE_BYTES",
    "STUDY_STEP_S",
]

#: default ``--max-steps``: about an hour of the compiled kernel on 2 cores
DEFAULT_MAX_STEPS = 5_000_000_000
#: resident memory of one Python process with numpy, scipy, numba and the kernels loaded
PROCESS_BASE_BYTES = 250 * 2**20
#: seconds per RK4 step of one run on one core: 4 right-hand sides, each a fixed part plus
#: one sine per disturbance component (measured on the compiled kernel: ~1.3 µs per step
#: with the Monte Carlo's 17 sinusoids on this project's 2-core machine)
_STEP_FIXED_S = 4 * 60e-9
#: one core's time per metric-grid step and run of the study kernels (Monte Carlo defaults,
#: either integrator: ~3.2-3.6 ms per 6,000-step run on this project's machine, quiet)
STUDY_STEP_S = 0.6e-6
_STEP_PER_SINE_S = 4 * 16e-9


#: largest step count an estimate carries (beyond it: refused as "at least 1e18")
_STEPS_CAP = 10**18


class BudgetExceededError(InvalidParameterError):
    """The study's estimate exceeds ``max_memory`` or ``max_steps``."""


def machine_memory() -> int:
    """Physical memory of this machine [bytes] (0 if unknown)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
        return 0


_UNITS = {"b": 1, "k": 2**10, "kb": 2**10, "kib": 2**10, "m": 2**20, "mb": 2**20,
          "mib": 2**20, "g": 2**30, "gb": 2**30, "gib": 2**30, "t": 2**40, "tb": 2**40,
          "tib": 2**40}
#: largest memory size accepted (8 EiB: what an int64 byte count holds)
MAX_BYTES = 2**63 - 1
_SIZE_HELP = "a number with an optional unit B, KB, MB, GB or TB, bare = MB (e.g. 4GB, 512MB)"


def parse_bytes(text: str | int | float, option: str = "--max-memory") -> int:
    """A memory size -> bytes: the one parser of every ``--max-memory``.

    ``"4GB"``, ``"512MB"``, ``"1.5g"``, ``"512MiB"`` (binary units: 1 KB = 1024 B); a bare
    number (``"4096"``, ``4096``) is **megabytes** everywhere. Raises
    :class:`InvalidParameterError` (one line naming the value) for anything else, for
    sizes <= 0, below one byte, non-finite or beyond 8 EiB.
    """
    if isinstance(text, bool):
        raise InvalidParameterError(f"{option}: a memory size is {_SIZE_HELP}, got {text!r}")
    shown = repr(text) if len(str(text)) <= 40 else f"{str(text)[:20]!r}...({len(str(text))} " \
        "characters)"
    if isinstance(text, (int, float)):
        if isinstance(text, int) and abs(text) > MAX_BYTES:
            raise InvalidParameterError(
                f"{option} {shown}: a memory size beyond 8 EiB; pass e.g. 4GB")
        value, unit = float(text), "mb"
    else:
        m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([A-Za-z]*)\s*",
                         str(text)) if len(str(text)) <= 64 else None
        if not m or (m.group(2) and m.group(2).lower() not in _UNITS):
            raise InvalidParameterError(f"{option}: a memory size is {_SIZE_HELP}, got {shown}")
        value, unit = float(m.group(1)), (m.group(2).lower() or "mb")
    if not value > 0:
        raise InvalidParameterError(
            f"{option}: a memory size must be > 0, got {shown}; pass e.g. 4GB")
    total = value * _UNITS[unit]
    if not math.isfinite(total) or total > MAX_BYTES:
        raise InvalidParameterError(
            f"{option} {shown}: a memory size beyond 8 EiB; pass e.g. 4GB")
    if total < 1:
        raise InvalidParameterError(
            f"{option} {shown}: a memory size below one byte; pass e.g. 512MB")
    return int(total)


def format_bytes(n: float) -> str:
    for unit, size in (("EB", 2**60), ("PB", 2**50), ("TB", 2**40), ("GB", 2**30),
                       ("MB", 2**20), ("KB", 2**10)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{int(n)} B"


def _format_time(s: float) -> str:
    if s < 120:
        return f"{s:.3g} s"
    if s < 7200:
        return f"{s / 60:.3g} min"
    if s < 2 * 86400:
        return f"{s / 3600:.3g} h"
    return f"{s / 86400:.3g} days"


@dataclass(frozen=True)
class StudyEstimate:
    """What a study will cost (see the module docstring for the model).

    Attributes
    ----------
    n_runs : int
        Closed-loop simulations (samples × controllers).
    steps_per_run : int
    total_steps : int
    memory_bytes : int
        Peak memory over every process of the study (client and workers).
    time_s : float
        Indicative wall time.
    cores : int
        Cores the estimate assumes.
    """

    n_runs: int
    steps_per_run: int
    total_steps: int
    memory_bytes: int
    time_s: float
    cores: int

    def describe(self) -> str:
        return (f"{self.n_runs:,} runs × {self.steps_per_run:,} steps = "
                f"{self.total_steps:.3g} integration steps, peak memory ≈ "
                f"{format_bytes(self.memory_bytes)}, time ≈ {_format_time(self.time_s)} on "
                f"{self.cores} core{'s' if self.cores != 1 else ''}")

    def to_dict(self) -> dict:
        return {"n_runs": self.n_runs, "steps_per_run": self.steps_per_run,
                "total_steps": self.total_steps, "memory_bytes": self.memory_bytes,
                "time_s": self.time_s, "cores": self.cores}


def estimate_study(*, n_samples: int, runs_per_sample: int, t_span_s: float, dt_s: float,
                   chunk_size: int, n_saved: int | None = None, n_sines: int = 0,
                   kept_columns: int = 0, input_columns: int = 0, workers: int = 1,
                   in_process: bool = True, cores: int | None = None,
                   step_cost_s: float | None = None) -> StudyEstimate:
    """Estimate a chunked study of fixed-step closed-loop runs.

    Parameters
    ----------
    n_samples, runs_per_sample : int
        Samples and simulations per sample (e.g. one per controller).
    t_span_s, dt_s : float
        Simulated span and step [s].
    chunk_size : int
        Samples per chunk (one chunk's runs are in memory at once per process).
    n_saved : int, optional
        Saved time points per run (default: every step).
    n_sines : int
        Sinusoids of the disturbance (cost per step).
    kept_columns : int
        Float64 columns kept in memory per sample for the summary.
    input_columns : int
        Float64 columns per sample in a chunk's results (inputs and metrics).
    workers : int
        Processes computing chunks at once (1 = in process).
    in_process : bool
        The chunks run in the client process (no separate workers).
    cores : int, optional
        Cores available (default ``os.cpu_count()``).
    step_cost_s : float, optional
        One core's time per step and run [s] (default: the full-buffer RK4 kernel's model,
        a fixed part plus one sine per component; :data:`STUDY_STEP_S` for the study
        kernels of :mod:`flexjoint._compiled.study_kernels`).
    """
    ratio = t_span_s / dt_s
    # astronomically long runs (t_span 1e308, dt 1e-300) are clamped: still refused
    steps = max(1, int(math.ceil(ratio - 1e-9))) if ratio < _STEPS_CAP else _STEPS_CAP
    saved = steps + 1 if n_saved is None else min(int(n_saved), _STEPS_CAP)
    runs = int(n_samples) * int(runs_per_sample)
    total = runs * steps
    cores = max(1, int(cores or os.cpu_count() or 1))
    chunk_bytes = int(chunk_size) * saved * 9 * 8 + int(chunk_size) * int(input_columns) * 8 * 4
    kept = int(n_samples) * int(kept_columns) * 8
    if in_process:
        mem = PROCESS_BASE_BYTES + chunk_bytes + kept
    else:
        mem = (PROCESS_BASE_BYTES + kept + 2 * workers * int(chunk_size) * int(input_columns) * 8
               + workers * (PROCESS_BASE_BYTES + chunk_bytes))
    per_step = (_STEP_FIXED_S + _STEP_PER_SINE_S * int(n_sines) if step_cost_s is None
                else float(step_cost_s))
    used = min(cores, max(1, workers)) if not in_process else cores
    time_s = total * per_step / used
    return StudyEstimate(n_runs=runs, steps_per_run=steps, total_steps=total,
                         memory_bytes=int(mem), time_s=float(time_s), cores=used)


#: memory per integration step of one elastic-joint arm run and joint (state, outputs,
#: torques; ~0.7 KB per step measured for the two-link arm)
ARM_STEP_BYTES_PER_JOINT = 360


def arm_step_cost_s(n_joints: int) -> float:
    """Indicative seconds per integration step of one arm run on one core (measured on this
    project's machine: planar2 ~5 µs, ur5 ~0.8 ms per step)."""
    return 5e-6 * (max(1, int(n_joints)) / 2.0) ** 4.6


def estimate_runs(*, runs: int, t_span_s: float, dt_s: float, bytes_per_step: float,
                  step_cost_s: float, kept_bytes: float = 0.0) -> StudyEstimate:
    """Estimate ``runs`` single simulations run one after the other in this process, each
    keeping every step (``bytes_per_step``) while it runs: the model of ``arm track`` and
    ``arm compare`` (the same :class:`StudyEstimate` as a study)."""
    ratio = t_span_s / dt_s
    steps = max(1, int(math.ceil(ratio - 1e-9))) if ratio < _STEPS_CAP else _STEPS_CAP
    runs = max(1, int(runs))
    total = min(runs * steps, _STEPS_CAP)
    mem = PROCESS_BASE_BYTES + min(float(steps) * float(bytes_per_step), 2.0**80) + kept_bytes
    return StudyEstimate(n_runs=runs, steps_per_run=steps, total_steps=total,
                         memory_bytes=int(mem), time_s=float(total) * float(step_cost_s),
                         cores=1)


def check_budget(estimate: StudyEstimate, *, max_memory: int | None = None,
                 max_steps: int | None = None, memory_options: str = "--chunk-size",
                 steps_options: str = "--samples or --dt") -> None:
    """Raise :class:`BudgetExceededError` if ``estimate`` exceeds a budget.

    ``max_memory`` defaults to half the machine's RAM, ``max_steps`` to
    :data:`DEFAULT_MAX_STEPS`; the message names the estimate, the limit and the options
    that lower the cost (or raise the limit: ``--max-memory`` / ``--max-steps``).
    """
    if max_memory is None:
        max_memory = machine_memory() // 2 or None
    if max_steps is None:
        max_steps = DEFAULT_MAX_STEPS
    over, fixes = [], []
    if max_memory is not None and estimate.memory_bytes > max_memory:
        over.append(f"--max-memory {format_bytes(max_memory)}")
        fixes.append(memory_options)
    if estimate.total_steps > max_steps:
        over.append(f"--max-steps {max_steps:.3g}")
        fixes.append(steps_options)
    if over:
        raise BudgetExceededError(
            f"refusing to start: estimated {estimate.describe()} exceeds {' and '.join(over)}; "
            f"lower {' or '.join(fixes)}, or raise "
            f"{' and '.join(o.split()[0] for o in over)}")
