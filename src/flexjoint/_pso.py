"""Global-best particle swarm optimisation (paper section 3.2 and section 4.1 steps 3-5).

The printed update (eq. 57) has two typos: the velocity update uses ``v^{k+1}`` on the
right-hand side and the cognitive term ``p_id^{k+1} − p_id^k`` (difference of two personal
bests). Implemented is the standard global-best PSO with inertia weight (Shi & Eberhart,
1998), which is what the surrounding text describes::

    v_i^{k+1} = w_k v_i^k + c1 r1 ⊙ (p_i^k − x_i^k) + c2 r2 ⊙ (g^k − x_i^k)
    x_i^{k+1} = x_i^k + v_i^{k+1}

``r1, r2 ~ U[0, 1)`` drawn independently per particle, dimension and iteration;
``w_k`` decreases linearly from ``w_start = 0.8`` to ``w_end = 0.4`` over the iterations;
``c1 = c2 = 2``; 50 particles (section 4.1).

Boundary handling (documented choice): velocities are clamped component-wise to
``±v_max_fraction·(hi − lo)``; a particle that leaves the box is put back on the violated
face (clip) and that velocity component is set to zero ("absorbing wall"). Every evaluated
position is therefore inside the bounds.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from flexjoint.errors import (
    InvalidParameterError,
    InvalidTypeError,
    check_bounds,
    check_in_range,
    check_int,
    check_positive,
)

__all__ = ["PSOResult", "pso", "resolve_rng"]


def resolve_rng(rng) -> tuple[np.random.Generator, int | None]:
    """``Generator | int | None`` -> (Generator, recorded seed).

    ``None`` draws fresh OS entropy and records it as the seed (so the run can be repeated);
    an ``int`` is used as the seed; a ``Generator`` is used as is (seed recorded as None).
    """
    if isinstance(rng, np.random.Generator):
        return rng, None
    if rng is None:
        seed = int(np.random.SeedSequence().entropy)
        return np.random.default_rng(seed), seed
    if isinstance(rng, bool) or not isinstance(rng, (int, np.integer)):
        raise InvalidTypeError(
            f"rng must be a numpy.random.Generator, an int seed or None, got "
            f"{type(rng).__name__} {rng!r}"
        )
    if rng < 0:
        raise InvalidParameterError(f"rng seed must be >= 0, got {int(rng)}; pass e.g. 0")
    return np.random.default_rng(int(rng)), int(rng)


@dataclass(frozen=True)
class PSOResult:
    """Outcome of :func:`pso`.

    Attributes
    ----------
    best_position : ndarray, shape (d,)
        Global best position found.
    best_cost : float
        Objective value at ``best_position``.
    history : ndarray, shape (iterations + 1,)
        Global best cost after initialisation (entry 0) and after each iteration
        (non-increasing).
    best_position_history : ndarray, shape (iterations + 1, d)
        Global best position after initialisation and after each iteration.
    n_evaluations : int
        Number of objective evaluations (particles × (iterations + 1)).
    seed : int or None
        Seed used (None when a Generator was passed).
    iterations, n_particles : int
    bounds : ndarray, shape (d, 2)
        The search box (LO, HI) per dimension.
    positions : ndarray, shape (iterations + 1, n_particles, d), or None
        Every swarm position, only with ``record_positions=True``.

    Examples
    --------
    >>> import numpy as np
    >>> import flexjoint as fj
    >>> res = fj.pso(lambda x: np.sum((x - 0.3) ** 2, axis=-1), [(-1, 1), (-1, 1)],
    ...              n_particles=20, iterations=50, rng=0)
    >>> bool(res.best_cost < 1e-6), res.history.shape      # best cost per iteration
    (True, (51,))
    """

    best_position: np.ndarray
    best_cost: float
    history: np.ndarray
    best_position_history: np.ndarray
    n_evaluations: int
    seed: int | None
    iterations: int
    n_particles: int
    bounds: np.ndarray
    options: dict = field(default_factory=dict)
    positions: np.ndarray | None = None

    def to_dict(self) -> dict:
        """Plain-data form (JSON friendly): best position and cost, histories, settings.

        Returns
        -------
        dict
            ``best_position``, ``best_cost``, ``history`` (best cost per iteration),
            ``best_position_history``, ``n_evaluations``, ``iterations``, ``n_particles``,
            ``bounds``, ``options`` and ``seed``, as lists and numbers.

        Examples
        --------
        >>> import numpy as np
        >>> import flexjoint as fj
        >>> res = fj.pso(lambda x: np.sum((x - 0.3) ** 2, axis=-1), [(-1, 1), (-1, 1)],
        ...              n_particles=20, iterations=50, rng=0)
        >>> d = res.to_dict()
        >>> d["n_evaluations"], [round(v, 3) for v in d["best_position"]]
        (1020, [0.3, 0.3])
        """
        out = {
            "best_position": self.best_position.tolist(),
            "best_cost": float(self.best_cost),
            "history": self.history.tolist(),
            "best_position_history": self.best_position_history.tolist(),
            "n_evaluations": int(self.n_evaluations),
            "seed": self.seed,
            "iterations": int(self.iterations),
            "n_particles": int(self.n_particles),
            "bounds": self.bounds.tolist(),
            "options": dict(self.options),
        }
        if self.positions is not None:
            out["positions"] = self.positions.tolist()
        return out


def _bounds_array(bounds) -> np.ndarray:
    try:
        rows = list(bounds)
    except TypeError:
        raise InvalidParameterError(
            f"bounds must be a sequence of (LO, HI) pairs, one per dimension, got {bounds!r}"
        ) from None
    if not rows:
        raise InvalidParameterError("bounds must contain at least one (LO, HI) pair")
    return np.array([check_bounds(f"bounds[{i}]", b) for i, b in enumerate(rows)], dtype=float)


def _physical_memory() -> int | None:
    """This machine's RAM in bytes (None where the OS does not say)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, OSError, ValueError):
        return None


def _check_swarm_memory(n: int, iters: int, d: int, record_positions: bool) -> None:
    """Refuse, before allocating, a swarm whose arrays would not fit in half the RAM.

    The swarm holds about ``(6 d + 4) n`` float64 values (positions, velocities, personal
    bests, random draws, costs), plus ``(iters + 1) n d`` with ``record_positions``."""
    need = 8.0 * ((6 * d + 4) * float(n) + (float(iters + 1) * n * d if record_positions
                                             else 0.0))
    ram = _physical_memory()
    if ram is not None and need > ram / 2:
        raise InvalidParameterError(
            f"a swarm of n_particles={n} ({d} dimensions, iterations={iters}"
            f"{', record_positions' if record_positions else ''}) needs about "
            f"{need / 2**30:.3g} GiB, more than half of this machine's {ram / 2**30:.3g} GiB; "
            "use fewer particles (the paper uses 50)")


def check_swarm(n_particles, iterations, d: int, *, w_start=0.8, w_end=0.4, c1=2.0, c2=2.0,
                v_max_fraction=0.2, record_positions: bool = False) -> tuple:
    """The validated swarm settings ``(n, iterations, w_start, w_end, c1, c2, v_max_fraction)``
    of every PSO (numpy and compiled); a swarm beyond half the RAM is refused here."""
    n = check_int("n_particles", n_particles, minimum=1)
    iters = check_int("iterations", iterations, minimum=1)
    w_start = check_in_range("w_start", w_start, 0.0, None, lo_open=False)
    w_end = check_in_range("w_end", w_end, 0.0, None, lo_open=False)
    c1 = check_in_range("c1", c1, 0.0, None, lo_open=False)
    c2 = check_in_range("c2", c2, 0.0, None, lo_open=False)
    vfrac = check_in_range("v_max_fraction", v_max_fraction, 0.0, 1.0, hi_open=False)
    check_positive("v_max_fraction", vfrac)
    _check_swarm_memory(n, iters, d, record_positions)
    return n, iters, w_start, w_end, c1, c2, vfrac


def pso(
    objective: Callable[[np.ndarray], np.ndarray],
    bounds,
    *,
    n_particles: int = 50,
    iterations: int = 100,
    w_start: float = 0.8,
    w_end: float = 0.4,
    c1: float = 2.0,
    c2: float = 2.0,
    v_max_fraction: float = 0.2,
    rng=None,
    record_positions: bool = False,
) -> PSOResult:
    """Minimise ``objective`` over a box with global-best PSO (corrected eq. 57).

    Parameters
    ----------
    objective : callable
        Vectorised over the swarm: ``objective(x)`` with ``x.shape == (n_particles, d)``
        returns shape ``(n_particles,)``. ``+inf`` is allowed (infeasible); NaN raises.
    bounds : sequence of (LO, HI)
        One pair per dimension, LO < HI, finite.
    n_particles : int
        Swarm size N (paper: 50).
    iterations : int
        Number of velocity/position updates (>= 1).
    w_start, w_end : float
        Inertia weight, decreased linearly from ``w_start`` (first update) to ``w_end``
        (last update) (paper: 0.8 -> 0.4).
    c1, c2 : float
        Cognitive and social acceleration constants (paper: 2, 2).
    v_max_fraction : float
        Velocity clamp as a fraction of each dimension's range, in (0, 1].
    rng : numpy.random.Generator, int or None
        Source of randomness (see :func:`resolve_rng`); recorded in the result.
    record_positions : bool
        Keep every swarm position (``result.positions``).

    Returns
    -------
    PSOResult
        The best position and cost, the history and the seed used.

    Raises
    ------
    InvalidParameterError
        Bounds that are not ``(LO, HI)`` pairs with LO < HI, a non-positive swarm size or
        iteration count, or a coefficient outside its range.

    Examples
    --------
    >>> import numpy as np
    >>> import flexjoint as fj
    >>> res = fj.pso(lambda x: np.sum((x - 0.3) ** 2, axis=-1), [(-1, 1), (-1, 1)],
    ...              n_particles=20, iterations=50, rng=0)
    >>> res.best_position.round(3), res.n_evaluations
    (array([0.3, 0.3]), 1020)
    """
    if not callable(objective):
        raise InvalidTypeError(f"objective must be callable, got {type(objective).__name__}")
    b = _bounds_array(bounds)
    d = b.shape[0]
    n, iters, w_start, w_end, c1, c2, vfrac = check_swarm(
        n_particles, iterations, d, w_start=w_start, w_end=w_end, c1=c1, c2=c2,
        v_max_fraction=v_max_fraction, record_positions=record_positions)
    gen, seed = resolve_rng(rng)
    lo, hi = b[:, 0], b[:, 1]
    span = hi - lo
    vmax = vfrac * span
    neg_vmax = -vmax

    def evaluate(x: np.ndarray) -> np.ndarray:
        f = np.asarray(objective(x), dtype=float)
        if f.shape != (n,):
            raise InvalidParameterError(
                f"objective must return shape ({n},) for input shape {x.shape}, got {f.shape}"
            )
        if np.isnan(f).any():
            i = int(np.flatnonzero(np.isnan(f))[0])
            raise InvalidParameterError(
                f"objective returned NaN at position {x[i].tolist()!r}; return +inf for "
                "infeasible points instead"
            )
        return f

    # initial swarm: uniform in the box, velocities uniform in ±v_max
    x = lo + span * gen.random((n, d))
    v = vmax * (2.0 * gen.random((n, d)) - 1.0)
    f = evaluate(x)
    pbest = x.copy()
    pcost = f.copy()
    g = int(np.argmin(pcost))
    gbest = pbest[g].copy()
    gcost = float(pcost[g])

    history = np.empty(iters + 1)
    ghist = np.empty((iters + 1, d))
    history[0] = gcost
    ghist[0] = gbest
    positions = np.empty((iters + 1, n, d)) if record_positions else None
    if positions is not None:
        positions[0] = x
    weights = np.linspace(w_start, w_end, iters) if iters > 1 else np.array([w_start])
    r = np.empty((2, n, d))
    tmp = np.empty((n, d))
    for k in range(iters):
        gen.random(out=r)  # bulk draw r1, r2
        # v = w v + c1 r1 (pbest − x) + c2 r2 (gbest − x), in place
        v *= weights[k]
        np.subtract(pbest, x, out=tmp)
        tmp *= r[0]
        tmp *= c1
        v += tmp
        np.subtract(gbest, x, out=tmp)
        tmp *= r[1]
        tmp *= c2
        v += tmp
        np.minimum(v, vmax, out=v)  # velocity clamp (min/max: cheaper than np.clip)
        np.maximum(v, neg_vmax, out=v)
        x += v
        out_of_box = (x < lo) | (x > hi)
        if out_of_box.any():  # absorbing walls: clip, zero that velocity component
            np.minimum(x, hi, out=x)
            np.maximum(x, lo, out=x)
            v[out_of_box] = 0.0
        f = evaluate(x)
        better = f < pcost
        if better.any():
            pbest[better] = x[better]
            pcost[better] = f[better]
            g = int(np.argmin(pcost))
            if pcost[g] < gcost:
                gcost = float(pcost[g])
                gbest = pbest[g].copy()
        history[k + 1] = gcost
        ghist[k + 1] = gbest
        if positions is not None:
            positions[k + 1] = x

    return PSOResult(
        best_position=gbest, best_cost=gcost, history=history, best_position_history=ghist,
        n_evaluations=n * (iters + 1), seed=seed, iterations=iters, n_particles=n,
        bounds=b, positions=positions,
        options={"w_start": w_start, "w_end": w_end, "c1": c1, "c2": c2,
                 "v_max_fraction": vfrac, "boundary": "clip+zero-velocity"},
    )
