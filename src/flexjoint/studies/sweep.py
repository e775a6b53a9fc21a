"""Parameter sweeps of the ``track`` simulation: grid and random designs, one row per run.

A design is a base setting of every ``track`` option (:data:`SWEEP_OPTIONS`, named
``section.key`` like the config file: ``plant.K``, ``controller.Ts``, ``simulation.dt``,
...), grid axes (``controller.Ts=0.5:2:16``: 16 values from 0.5 to 2; or a list
``controller.kind=fixed-time,finite-time``) whose cartesian product is taken (the last axis
varies fastest), and random axes (``plant.J_l=uniform:6:10``, see
:func:`flexjoint.studies.sampling.parse_distribution`) drawn ``samples`` times at every
grid point. Run ``i`` is grid point ``i // samples``, replicate ``i % samples``.

Runs are computed chunk by chunk by :func:`flexjoint.studies.runner.run_chunked` (so a
sweep is seeded, resumable and runs on any executor, like the Monte Carlo); inside a chunk
the runs that share the plant, controller kind (and form of f(e1)) and sample time, step,
duration, solver, initial condition, feed-forward and tolerance go to one
``flexjoint.simulate(plant, controllers, references, ..., reduce=Reduce(tol=...),
on_failure="flag")`` call: the numbers
of ``flexjoint track`` (the controller's model is the plant; the controller is sampled every
``controller.sample_time``, default 5e-4 s, zero-order hold; 0 = the continuous loop), reduced
to the per-run metrics of :mod:`flexjoint.simulation.reduce` (``result.metrics``, the one
definition). The integrator choice and its fallback are the driver's: a row records the
driver's ``fallback`` (empty when none), its ``status``, whether it ``diverged`` and, for a
failed run (whose metrics are nan, never a number), the driver's ``message`` of that run
simulated alone with its histories (the joint, the quantity, the time and the bound).

Random values are drawn from the chunk's generator (seed, chunk) through
:func:`flexjoint.studies.sampling.draw`, one block for the rows of the chunk.
"""

from __future__ import annotations

import itertools
import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from flexjoint.errors import (
    DoubtfulSettingWarning,
    InvalidParameterError,
    check_int,
    reject_unknown,
)
from flexjoint.simulation.reduce import METRICS
from flexjoint.studies.sampling import Distribution, LogUniform, Normal, Uniform, parse_distribution
from flexjoint.studies.sweep_spec import (
    ROW_STATUS,
    SweepCommand,
    _Opt,
    empty_column,
    reduced_rows,
    require_duration_after,
    require_sample_time_within,
    runs_one_by_one,
)

__all__ = [
    "SWEEP_OPTIONS",
    "SWEEP_SOLVERS",
    "METRIC_COLUMNS",
    "COMMANDS",
    "SweepCommand",
    "sweep_command",
    "SweepDesign",
    "SweepTask",
    "parse_grid",
    "parse_random",
    "parse_setting",
    "design_from_strings",
    "run_sweep",
    "sweep_summary",
]


def _track_default(key: str, section: str = "simulation"):
    """``flexjoint track``'s default of ``[section] key`` (the one option schema)."""
    from flexjoint.config import default_value

    return default_value("track", section, key)


#: solvers a track sweep can name (``simulation.method``; flexjoint.simulate's names)
SWEEP_SOLVERS = ("auto", "rk4", "rk4-zoh", "scipy", "rk4-compiled", "dopri-compiled",
                 "dop853-compiled")
#: the solvers of the continuous loop (they need ``controller.sample_time = 0``)
CONTINUOUS_SOLVERS = ("rk4", "scipy", "rk4-compiled", "dopri-compiled", "dop853-compiled")


#: every option of ``track`` a sweep can set (defaults: ``flexjoint track``'s)
SWEEP_OPTIONS: dict[str, _Opt] = {
    "plant.K": _Opt(120.0, "pos", unit="N·m/rad"),
    "plant.J_m": _Opt(10.0, "pos", unit="kg·m²"),
    "plant.J_l": _Opt(8.0, "pos", unit="kg·m²"),
    "plant.Mgl": _Opt(10.0, "nonneg", unit="N·m"),
    "trajectory.eps6": _Opt(4.2146e-3, "real"),
    "trajectory.tf": _Opt(2.928, "pos", unit="s"),
    "trajectory.eta0_deg": _Opt(5.0, "real", unit="deg"),
    "trajectory.etaf_deg": _Opt(45.0, "real", unit="deg"),
    "controller.kind": _Opt("fixed-time", "choice", ("fixed-time", "finite-time")),
    "controller.alpha": _Opt(0.6, "unit"),
    "controller.xi": _Opt(0.55, "pos"),
    "controller.Te": _Opt(0.3, "pos", unit="s"),
    "controller.Ts": _Opt(1.0, "pos", unit="s"),
    "controller.alpha_s": _Opt(0.1, "unit"),
    "controller.fe1": _Opt("c1", "choice", ("c1", "literal")),
    "controller.q1": _Opt(70.0, "pos"),
    "controller.q2": _Opt(90.0, "pos"),
    "controller.alpha1": _Opt(0.2, "unit"),
    "controller.alpha2": _Opt(0.3, "unit"),
    "controller.kappa1": _Opt(3.0, "nonneg"),
    "controller.kappa2": _Opt(1.0, "nonneg"),
    "controller.omega_sgn": _Opt(30.0, "pos"),
    "controller.sample_time": _Opt(_track_default("sample_time", "controller"), "nonneg",
                                   unit="s"),
    "simulation.dt": _Opt(_track_default("dt"), "pos", unit="s"),
    "simulation.duration": _Opt(_track_default("duration"), "pos", unit="s"),
    "simulation.tol": _Opt(1e-3, "pos", unit="rad"),
    # the solver of flexjoint.simulate ("auto": the driver's policy, for a sampled controller
    # the compiled RK4 with zero-order hold); the continuous-loop solvers need
    # controller.sample_time = 0, "rk4-zoh" (the numpy reference of the sampled loop) > 0
    "simulation.method": _Opt("auto", "choice", SWEEP_SOLVERS),
    "simulation.initial_condition": _Opt("rest_at_zero", "choice",
                                         ("rest_at_zero", "on_reference")),
    "simulation.gravity_compensation": _Opt(False, "bool"),
}
_ALIASES = {"controller.T_s": "controller.Ts", "controller.T_e": "controller.Te",
            "simulation.x0": "simulation.initial_condition",
            "controller.omega": "controller.omega_sgn"}

#: per-run result columns: the metrics of ``reduce=`` (:data:`flexjoint.simulation.reduce.
#: METRICS`, SI units), then the run's status columns (:data:`ROW_STATUS`)
METRIC_COLUMNS = (*METRICS, *ROW_STATUS)


#: commands a sweep can run (``arm-track``, :data:`flexjoint.studies.arm_sweep.ARM_TRACK`, is
#: added on first use)
COMMANDS: dict[str, SweepCommand] = {}


def sweep_command(name: str) -> SweepCommand:
    """The :class:`SweepCommand` called ``name`` (``"track"`` or ``"arm-track"``)."""
    if name == "arm-track" and name not in COMMANDS:
        from flexjoint.studies.arm_sweep import ARM_TRACK

        COMMANDS[name] = ARM_TRACK
    if name not in COMMANDS:
        raise InvalidParameterError(
            f"a sweep runs one of {', '.join(map(repr, ('track', 'arm-track')))}, got {name!r}")
    return COMMANDS[name]


def _key(name: str, command: str = "track") -> str:
    cmd = sweep_command(command)
    name = name.strip()
    name = cmd.aliases.get(name, name)
    if name not in cmd.options:
        reject_unknown([name], cmd.options, context=f"{command} sweep options (section.key)")
    return name


def _check_value(key: str, value: Any, command: str = "track") -> Any:
    opt = sweep_command(command).options[key]
    if opt.kind == "choice":
        v = str(value).strip().lower().replace("_", "-") if key == "controller.kind" else \
            str(value).strip().lower()
        if v not in opt.choices:
            raise InvalidParameterError(
                f"{key} must be one of {', '.join(opt.choices)}, got {value!r}")
        return v
    if opt.kind == "bool":
        if isinstance(value, (bool, np.bool_)):
            return bool(value)
        v = str(value).strip().lower()
        if v in ("true", "1", "yes", "on"):
            return True
        if v in ("false", "0", "no", "off"):
            return False
        raise InvalidParameterError(f"{key} must be true or false, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidParameterError(f"{key} must be a number, got {value!r}") from None
    unit = f" {opt.unit}" if opt.unit else ""
    if not math.isfinite(v):
        raise InvalidParameterError(f"{key} must be finite, got {value!r}")
    if opt.kind == "pos" and not v > 0:
        raise InvalidParameterError(f"{key} must be > 0{unit}, got {v!r}")
    if opt.kind == "nonneg" and not v >= 0:
        raise InvalidParameterError(f"{key} must be >= 0{unit}, got {v!r}")
    if opt.kind == "unit" and not 0 < v < 1:
        raise InvalidParameterError(f"{key} must lie in (0, 1), got {v!r}")
    return v


def _split(text: str, what: str, command: str = "track") -> tuple[str, str]:
    if not isinstance(text, str) or "=" not in text:
        raise InvalidParameterError(
            f"{what} must look like section.key=VALUES (e.g. controller.Ts=0.5:2:16), got "
            f"{text!r}")
    key, _, val = text.partition("=")
    return _key(key, command), val.strip()


def parse_grid(text: str, command: str = "track") -> tuple[str, list[Any]]:
    """``"controller.Ts=0.5:2:16"`` -> ``("controller.Ts", [16 values])``; also ``a,b,c``."""
    key, val = _split(text, "--grid", command)
    opt = sweep_command(command).options[key]
    parts = val.split(":")
    if len(parts) == 3 and opt.kind not in ("choice", "bool"):
        lo, hi = (_check_value(key, p, command) for p in parts[:2])
        try:
            n = int(parts[2])
        except ValueError:
            raise InvalidParameterError(
                f"--grid {text!r}: the number of points N in LO:HI:N must be an integer, got "
                f"{parts[2]!r}") from None
        if not 1 <= n <= 100_000:
            raise InvalidParameterError(f"--grid {text!r}: N must be in [1, 100000], got {n}")
        values = np.linspace(lo, hi, n).tolist() if n > 1 else [lo]
        values = [_check_value(key, v, command) for v in values]
        if len(set(map(repr, values))) != len(values):     # degenerate: identical runs
            raise InvalidParameterError(
                f"--grid {text!r} gives {n} runs with " + (
                    f"the same value {lo!r} (LO == HI)" if lo == hi else
                    "repeated values (the range is too narrow for N points)")
                + f"; use --set {key}={lo!r} for one value, or LO < HI")
        return key, values
    if len(parts) != 1 or not val:
        raise InvalidParameterError(
            f"--grid {text!r}: give LO:HI:N (N evenly spaced values) or a list v1,v2,...")
    values = [_check_value(key, v, command) for v in val.split(",")]
    if len(set(map(repr, values))) != len(values):
        raise InvalidParameterError(f"--grid {text!r} repeats a value")
    return key, values


def parse_random(text: str, command: str = "track") -> tuple[str, Distribution]:
    """``"plant.J_l=uniform:6:10"`` -> ``("plant.J_l", Uniform(6, 10))`` (numeric options)."""
    key, val = _split(text, "--random", command)
    if sweep_command(command).options[key].kind in ("choice", "bool"):
        raise InvalidParameterError(
            f"--random {key}: only numeric options can be drawn; use --grid {key}=a,b")
    dist = parse_distribution(val)
    lo, hi = _support(dist)
    if lo == hi:          # uniform:6:6, normal:8:0: every draw is the same value
        raise InvalidParameterError(
            f"--random {text!r} draws the constant {lo!r} every time (a degenerate "
            f"distribution); use --set {key}={lo!r}, or a spread > 0")
    for end in (lo, hi):
        try:
            _check_value(key, end, command)
        except InvalidParameterError as exc:
            raise InvalidParameterError(
                f"--random {text!r} can draw values outside the valid range ({exc})") from None
    return key, dist


def parse_setting(text: str, command: str = "track") -> tuple[str, Any]:
    """``"simulation.dt=1e-3"`` -> ``("simulation.dt", 0.001)`` (a fixed base value)."""
    key, val = _split(text, "--set", command)
    return key, _check_value(key, val, command)


def _support(dist: Distribution) -> tuple[float, float]:
    if isinstance(dist, (Uniform, LogUniform)):
        return dist.lo, dist.hi
    if isinstance(dist, Normal):
        return dist.mean - dist.truncate * dist.sd, dist.mean + dist.truncate * dist.sd
    raise InvalidParameterError(f"unsupported distribution {dist!r}")  # pragma: no cover


@dataclass(frozen=True)
class SweepDesign:
    """A validated sweep: base values, grid axes, random axes and replicates.

    Attributes
    ----------
    base : dict
        Value of every option of the command (:data:`SWEEP_OPTIONS` for ``track``) not swept.
    grid : tuple of (key, tuple of values)
    random : tuple of (key, Distribution)
    samples : int
        Random draws per grid point (1 without random axes).
    command : {"track", "arm-track"}
        What every run is (:func:`sweep_command`).
    """

    base: dict
    grid: tuple[tuple[str, tuple[Any, ...]], ...] = ()
    random: tuple[tuple[str, Distribution], ...] = ()
    samples: int = 1
    command: str = "track"

    def __post_init__(self) -> None:
        keys = [k for k, _ in self.grid] + [k for k, _ in self.random]
        dup = {k for k in keys if keys.count(k) > 1}
        if dup:
            raise InvalidParameterError(f"{', '.join(sorted(dup))} is swept more than once")
        check_int("samples", self.samples, minimum=1)
        if self.samples > 1 and not self.random:
            raise InvalidParameterError(
                "--samples N > 1 needs a --random axis (a grid point is deterministic)")
        sweep_command(self.command).check(self)

    @property
    def n_grid(self) -> int:
        return math.prod(len(v) for _, v in self.grid) if self.grid else 1

    @property
    def n_runs(self) -> int:
        return self.n_grid * self.samples

    @property
    def swept(self) -> list[str]:
        return [k for k, _ in self.grid] + [k for k, _ in self.random]

    def _range(self, key: str) -> tuple[Any, Any]:
        for k, v in self.grid:
            if k == key:
                return min(v), max(v)
        for k, d in self.random:
            if k == key:
                return _support(d)
        return self.base[key], self.base[key]

    def value_range(self, key: str) -> tuple[Any, Any]:
        """Smallest and largest value ``key`` takes in the design."""
        return self._range(key)

    def _check_pairs(self) -> None:
        """Relations between ``track`` options that every run must satisfy (on the ranges)."""
        if "fixed-time" in self._range("controller.kind"):
            ts_lo, _ = self._range("controller.Ts")
            _, te_hi = self._range("controller.Te")
            if not ts_lo > te_hi:
                raise InvalidParameterError(
                    f"every run needs controller.Ts > controller.Te (Assumption 3), but the "
                    f"sweep reaches Ts={ts_lo!r} s with Te={te_hi!r} s; narrow the ranges")
        require_duration_after(self, "trajectory.tf")
        d_lo, _ = self._range("simulation.duration")
        _, dt_hi = self._range("simulation.dt")
        if not dt_hi < d_lo:
            raise InvalidParameterError(
                f"simulation.dt must be < simulation.duration, got dt up to {dt_hi!r} s and "
                f"duration from {d_lo!r} s")
        e0 = self._range("trajectory.eta0_deg")
        ef = self._range("trajectory.etaf_deg")
        if e0[0] == e0[1] == ef[0] == ef[1]:
            raise InvalidParameterError("trajectory.eta0_deg and etaf_deg must differ")
        require_sample_time_within(self)
        ts_lo, ts_hi = self._range("controller.sample_time")
        solvers = self.choices("simulation.method")
        continuous = sorted(solvers & set(CONTINUOUS_SOLVERS))
        if continuous and ts_hi > 0:
            raise InvalidParameterError(
                f"simulation.method {continuous[0]} integrates the continuous loop but the "
                f"controller is sampled (controller.sample_time up to {ts_hi!r} s); use "
                "--set controller.sample_time=0, or simulation.method=auto")
        if "rk4-zoh" in solvers and ts_lo == 0:
            raise InvalidParameterError(
                "simulation.method rk4-zoh samples the controller, but controller.sample_time "
                "reaches 0 (continuous); give it a sample time > 0 or use simulation.method=auto")

    def choices(self, key: str) -> set:
        """The values option ``key`` takes in the design (a grid axis, else its base)."""
        for k, v in self.grid:
            if k == key:
                return set(v)
        return {self.base[key]}

    def to_dict(self) -> dict[str, Any]:
        out = {"base": dict(self.base), "grid": [[k, list(v)] for k, v in self.grid],
               "random": [[k, d.spec()] for k, d in self.random], "samples": self.samples,
               "n_runs": self.n_runs}
        if self.command != "track":         # (track designs keep their recorded identity)
            out["command"] = self.command
        return out

    def rows(self, start: int, stop: int, rng: np.random.Generator | None) -> dict[str, list]:
        """Option values of runs ``start..stop-1`` (``{key: list}``; random from ``rng``)."""
        n = stop - start
        out: dict[str, list] = {k: [v] * n for k, v in self.base.items()}
        if self.grid:
            shape = [len(v) for _, v in self.grid]
            g = (np.arange(start, stop) // self.samples)
            idx = np.unravel_index(g, shape)
            for (k, values), ii in zip(self.grid, idx, strict=True):
                out[k] = [values[int(j)] for j in ii]
        if self.random:
            from flexjoint.studies.sampling import draw

            if rng is None:
                raise InvalidParameterError("a random design needs a generator")
            d = draw(dict(self.random), rng, n)
            for k, _ in self.random:
                out[k] = d[k].tolist()
        return out


def design_from_strings(grid: Sequence[str] = (), random: Sequence[str] = (),
                        settings: Sequence[str] = (), samples: int | None = None,
                        base: Mapping[str, Any] | None = None,
                        command: str = "track") -> SweepDesign:
    """Build a :class:`SweepDesign` from CLI strings (``--grid``, ``--random``, ``--set``)."""
    values = {k: o.default for k, o in sweep_command(command).options.items()}
    for k, v in (base or {}).items():
        values[_key(k, command)] = _check_value(_key(k, command), v, command)
    for s in settings:
        k, v = parse_setting(s, command)
        values[k] = v
    g = tuple((k, tuple(v)) for k, v in (parse_grid(x, command) for x in grid))
    r = tuple(parse_random(x, command) for x in random)
    if not g and not r:
        raise InvalidParameterError(
            "nothing to sweep: give at least one --grid section.key=LO:HI:N or --random "
            "section.key=uniform:LO:HI")
    n = (1 if not r else 100) if samples is None else check_int("--samples", samples)
    swept = {k for k, _ in g} | {k for k, _ in r}
    return SweepDesign(base={k: v for k, v in values.items() if k not in swept}, grid=g,
                       random=r, samples=n, command=command)


# ------------------------------------------------------------------------------ running
def _build_run(row: Mapping[str, Any]):
    from flexjoint.control import FiniteTimeNTSMC, FixedTimeNTSMC
    from flexjoint.models.params import JointParams
    from flexjoint.trajectories import HOTP

    params = JointParams(K=row["plant.K"], J_m=row["plant.J_m"], J_l=row["plant.J_l"],
                         Mgl=row["plant.Mgl"])
    ts = float(row["controller.sample_time"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)   # the paper's xi = 0.55
        if row["controller.kind"] == "fixed-time":
            ctrl = FixedTimeNTSMC(alpha=row["controller.alpha"], xi=row["controller.xi"],
                                  T_e=row["controller.Te"], T_s=row["controller.Ts"],
                                  alpha_s=row["controller.alpha_s"], fe1=row["controller.fe1"],
                                  sample_time=ts)
        else:
            ctrl = FiniteTimeNTSMC(q1=row["controller.q1"], q2=row["controller.q2"],
                                   alpha1=row["controller.alpha1"],
                                   alpha2=row["controller.alpha2"],
                                   kappa1=row["controller.kappa1"],
                                   kappa2=row["controller.kappa2"],
                                   omega=row["controller.omega_sgn"], sample_time=ts)
    ref = HOTP(row["trajectory.eps6"], row["trajectory.tf"],
               math.radians(row["trajectory.eta0_deg"]), math.radians(row["trajectory.etaf_deg"]))
    return params, ctrl, ref


def _call(row: Mapping[str, Any]) -> dict[str, Any]:
    """The keywords of the ``simulate`` call of ``row`` (and its group): span, step, solver,
    initial condition, feed-forward, the reduction and ``on_failure="flag"``."""
    from flexjoint.simulation.reduce import Reduce

    return dict(t_span=(0.0, float(row["simulation.duration"])),
                dt=float(row["simulation.dt"]), solver=str(row["simulation.method"]),
                initial_condition=str(row["simulation.initial_condition"]),
                feedforward="static" if row["simulation.gravity_compensation"] else "none",
                reduce=Reduce(tol=float(row["simulation.tol"])), on_failure="flag")


def _run_group(rows: list[dict[str, Any]]) -> dict[str, np.ndarray]:
    """The runs of one group key (:func:`_track_group_key`): ``{column: array}`` of
    :data:`METRIC_COLUMNS`, in the order of ``rows``.

    Runs that share the law, its gains and the plan but not the plant are one batch whose
    controllers each know their own plant (``model=`` the plants: one controller model per
    run, as ``track`` runs each alone); the others go by plant (:func:`_run_plant_group`).
    """
    from flexjoint.simulation import simulate

    built = [_build_run(r) for r in rows]
    by_law: dict[tuple, list[int]] = {}
    for i, r in enumerate(rows):
        by_law.setdefault(tuple(sorted((k, v) for k, v in r.items() if k.startswith(
            ("controller.", "trajectory.")))), []).append(i)
    parts: list[tuple[list[int], dict[str, np.ndarray]]] = []
    rest: list[int] = []
    kw = _call(rows[0])
    from flexjoint.simulation.driver import MODEL_BATCH_BACKENDS

    # one model per run: the plan itself tracked, on a backend that packs per-run models
    per_run_models = kw["feedforward"] == "none" and kw["solver"] in (
        "auto", "auto-fixed", *MODEL_BATCH_BACKENDS)
    for idx in by_law.values():
        plants = [built[i][0] for i in idx]
        if not per_run_models or len(idx) < 2 or len(set(plants)) < 2:
            rest.extend(idx)
            continue
        ctrl, ref = built[idx[0]][1], built[idx[0]][2]
        res = simulate(plants, ctrl, ref, model=plants, **kw)
        parts.append((idx, reduced_rows(
            res, len(idx), METRICS, alone=lambda j, plants=plants, ctrl=ctrl, ref=ref:
            simulate(plants[j], ctrl, ref, **{**kw, "reduce": None}))))
    by_plant: dict[Any, list[int]] = {}
    for i in sorted(rest):
        by_plant.setdefault(built[i][0], []).append(i)
    for idx in by_plant.values():
        parts.append((idx, _run_plant_group([rows[i] for i in idx], [built[i] for i in idx])))
    order = np.concatenate([np.asarray(idx, dtype=np.int64) for idx, _ in parts])
    inverse = np.empty_like(order)
    inverse[order] = np.arange(order.size)
    return {k: np.concatenate([p[k] for _, p in parts])[inverse] for k in METRIC_COLUMNS}


def _run_plant_group(rows: list[dict[str, Any]], built) -> dict[str, np.ndarray]:
    """One ``simulate(..., reduce=...)`` call (or row by row) for runs that share the plant;
    ``{column: array}`` of :data:`METRIC_COLUMNS`."""
    from flexjoint.simulation import simulate

    r0 = rows[0]
    plant = built[0][0]                     # one plant per group: the controller's model
    ctrls = [b[1] for b in built]
    refs = [b[2] for b in built]
    kw = _call(r0)

    def alone(i: int):                  # a failed run's full message: the run with histories
        return simulate(plant, ctrls[i], refs[i], **{**kw, "reduce": None})

    if len(ctrls) > 1 and _row_by_row(plant, ctrls, refs, kw):
        return runs_one_by_one([(plant, c, r, kw) for c, r in zip(ctrls, refs, strict=True)],
                               METRICS, METRIC_COLUMNS, alone=True)
    single = len(ctrls) == 1
    res = simulate(plant, ctrls[0] if single else ctrls, refs[0] if single else refs, **kw)
    return reduced_rows(res, len(ctrls), METRICS, alone=alone)


def _row_by_row(plant, ctrls, refs, kw) -> bool:
    """Whether a group runs row by row: when its batch (one plant, several laws and plans)
    would be reduced by the driver from full histories but a single run is reduced in the
    kernel (the reducing kernels share one law and plan over a batch): no histories kept,
    the same numbers (``describe_simulation`` says where each reduces)."""
    from flexjoint.simulation.driver import describe_simulation

    how = {k: v for k, v in kw.items() if k != "on_failure"}
    if describe_simulation(plant, ctrls, refs, **how).get("reduce", "").startswith("in the"):
        return False
    return describe_simulation(plant, ctrls[0], refs[0], **how).get("reduce",
                                                                    "").startswith("in the")


def _encode(key: str, values: list, command: str = "track") -> np.ndarray:
    opt = sweep_command(command).options[key]
    if opt.kind == "choice":
        return np.array([opt.choices.index(v) for v in values], dtype=np.int64)
    if opt.kind == "bool":
        return np.array(values, dtype=bool)
    return np.asarray(values, dtype=float)


def decode_column(key: str, values: np.ndarray, command: str = "track") -> np.ndarray:
    """Chunk column -> values (choice options are stored as their index)."""
    opt = sweep_command(command).options[key]
    if opt.kind == "choice":
        return np.array(opt.choices, dtype=object)[np.asarray(values, dtype=np.int64)]
    return values


def column_name(key: str) -> str:
    """Identifier used in chunk files for an option: ``plant.K`` -> ``plant__K``."""
    return key.replace(".", "__")


@dataclass(frozen=True)
class SweepTask:
    """One chunk of a sweep (picklable): option values of its rows, then the metrics."""

    design: SweepDesign

    def __call__(self, chunk) -> dict[str, np.ndarray]:
        d = self.design
        cmd = sweep_command(d.command)
        values = d.rows(chunk.start, chunk.stop, chunk.rng if d.random else None)
        n = chunk.size
        rows = [{k: values[k][i] for k in values} for i in range(n)]
        groups: dict[tuple, list[int]] = {}
        for i, r in enumerate(rows):
            groups.setdefault(cmd.group_key(r), []).append(i)
        out: dict[str, np.ndarray] = {"run": np.arange(chunk.start, chunk.stop)}
        for k in d.swept:
            out[column_name(k)] = _encode(k, values[k], d.command)
        res = {k: empty_column(k, n) for k in cmd.metrics}
        for idx in groups.values():
            m = cmd.run_group([rows[i] for i in idx])
            for k, v in m.items():
                res[k][idx] = v
        out.update(res)
        return out


def sweep_integrator(design: SweepDesign, method: str, kind: str,
                     sample_time: float) -> dict[str, Any]:
    """How the runs of ``simulation.method`` ``method``, ``controller.kind`` ``kind`` and
    ``controller.sample_time`` ``sample_time`` are integrated (the summary's
    ``integrators``): :func:`flexjoint.simulation.driver.describe_simulation` of such a run
    of the design (its first grid point; a random axis at the low end of its support), i.e.
    the backend ``simulate`` picks, its step, whether ``reduce=`` is folded into the kernel
    and the auto fallback (which every row that used it names in its ``fallback`` column)."""
    from flexjoint.simulation.driver import describe_simulation

    row = dict(design.base)
    row.update({k: v[0] for k, v in design.grid})
    row.update({k: _support(dist)[0] for k, dist in design.random})
    row.update({"simulation.method": method, "controller.kind": kind,
                "controller.sample_time": sample_time})
    plant, ctrl, ref = _build_run(row)
    kw = _call(row)
    kw.pop("on_failure")
    return describe_simulation(plant, ctrl, ref, **kw)


def _axis_values(design: SweepDesign, key: str) -> list:
    for k, v in design.grid:
        if k == key:
            return list(v)
    return [design.base[key]]


def sweep_summary(design: SweepDesign, table: Mapping[str, np.ndarray]) -> dict[str, Any]:
    """Per-metric statistics over all runs, the best run of the best metric and, for
    ``track`` sweeps, the integrators used (:func:`sweep_integrator` per method and law of
    the design)."""
    cmd = sweep_command(design.command)
    out: dict[str, Any] = {"n_runs": design.n_runs,
                           "diverged": int(np.sum(table["diverged"])),
                           "failed": int(np.sum(np.asarray(table["status"]) != 0)),
                           "fallback": int(np.sum(np.asarray(table["fallback"]) != "")),
                           "metrics": {}}
    if design.command == "track":
        # per solver and sample time of the design (a random sample time: its support's ends)
        times = (list(design.value_range("controller.sample_time"))
                 if "controller.sample_time" in dict(design.random)
                 else _axis_values(design, "controller.sample_time"))
        out["integrators"] = {f"{m}/{kind}/{ts:g} s": sweep_integrator(design, m, kind, ts)
                              for m in _axis_values(design, "simulation.method")
                              for kind in _axis_values(design, "controller.kind")
                              for ts in times}
    for k in cmd.numeric:
        v = np.asarray(table[k], dtype=float)
        ok = v[np.isfinite(v)]
        row: dict[str, Any] = {"n_valid": int(ok.size)}
        if ok.size:
            row.update(mean=float(ok.mean()), std=float(ok.std()), min=float(ok.min()),
                       p50=float(np.percentile(ok, 50)), max=float(ok.max()))
        out["metrics"][k] = row
    amp = np.asarray(table[cmd.best_metric], dtype=float)
    if np.isfinite(amp).any():
        i = int(np.nanargmin(amp))
        out["best_residual_run"] = {
            "run": i, **{k: _jsonable(decode_column(k, table[column_name(k)][i: i + 1],
                                                    design.command)[0])
                         for k in design.swept},
            cmd.best_metric: float(amp[i])}
    return out


def _jsonable(v):
    return v.item() if hasattr(v, "item") else v


def run_sweep(design: SweepDesign, *, seed: int = 0, store=None, out_dir=None,
              resume: bool = False, executor=None, progress=None, chunk_size: int = 100):
    """Run a sweep (see the module docstring); returns the runner's ChunkedRunResult."""
    from flexjoint.studies.runner import run_chunked

    if not isinstance(design, SweepDesign):
        raise InvalidParameterError(f"design must be a SweepDesign, got {type(design).__name__}")
    return run_chunked(SweepTask(design), design.n_runs, chunk_size=chunk_size, seed=seed,
                       store=store, out_dir=out_dir, resume=resume, executor=executor,
                       progress=progress, meta={"design": design.to_dict()},
                       command="sweep")


def grid_points(design: SweepDesign) -> list[tuple]:
    """Every grid point (cartesian product, last axis fastest)."""
    return list(itertools.product(*[v for _, v in design.grid]))


def _track_group_key(r: Mapping[str, Any]) -> tuple:
    """Runs that may share ``simulate`` calls (:func:`_run_group`): the law and its form of
    f(e1), its sample time and everything of the call but the plant (each controller's model
    is its own plant, as in ``track``), the numeric gains and the plan."""
    return (r["controller.kind"], r["controller.fe1"], r["controller.sample_time"],
            r["simulation.dt"],
            r["simulation.duration"], r["simulation.method"], r["simulation.initial_condition"],
            r["simulation.gravity_compensation"], r["simulation.tol"])


COMMANDS["track"] = SweepCommand(
    name="track", options=SWEEP_OPTIONS, aliases=_ALIASES, metrics=METRIC_COLUMNS,
    group_key=_track_group_key, run_group=lambda rows: _run_group(rows),
    check=SweepDesign._check_pairs, best_metric="residual_rad",
    figure_metrics=("residual_rad", "convergence_time_s"))
