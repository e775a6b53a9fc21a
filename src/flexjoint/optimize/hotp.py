"""PSO of the HOTP residual vibration over (ε6, t_f) (paper section 3.2, eq. 48, Fig. 8a)."""

from __future__ import annotations

import difflib
from dataclasses import dataclass

import numpy as np

from flexjoint._pso import check_swarm
from flexjoint.analysis.vibration import _hotp_residual_unchecked
from flexjoint.errors import (
    InvalidParameterError,
    InvalidTypeError,
    UnknownKeywordError,
    check_bounds,
)
from flexjoint.models.params import JointParams
from flexjoint.optimize.pso import PSOResult, pso, resolve_rng

__all__ = ["TF_MIN_S", "HOTPOptimum", "optimize_hotp", "hotp_objective"]

#: default positive lower bound of t_f [s]: the paper's bound 0 < t_f <= 5 is open at 0;
#: the residual tends to 1 (per unit move) as t_f -> 0, so this bound is never active.
TF_MIN_S = 0.01


_BACKENDS = ("compiled", "numpy")
_PSO_OPTIONS = ("w_start", "w_end", "c1", "c2", "v_max_fraction")
_ALLOWED = ("params", "eps6_bounds", "tf_bounds", "n_particles", "iterations", "rng",
            "record_positions", "backend", *_PSO_OPTIONS)
#: common misnomers -> the keyword meant (difflib finds no close match for these)
_ALIASES = {"seed": "rng", "random_state": "rng", "generator": "rng", "n_iter": "iterations",
            "n_iterations": "iterations", "iters": "iterations", "swarm_size": "n_particles",
            "particles": "n_particles", "w": "w_start", "inertia": "w_start"}


def _check_pso_options(options: dict) -> None:
    """Reject an unknown keyword of :func:`optimize_hotp` with a suggestion."""
    for key in options:
        if key in _PSO_OPTIONS:
            continue
        close = _ALIASES.get(str(key)) or next(
            iter(difflib.get_close_matches(str(key), _ALLOWED, n=1)), None)
        hint = (f"did you mean {close!r}?" if close
                else f"allowed: {', '.join(sorted(_ALLOWED))}")
        raise UnknownKeywordError(f"unknown keyword {key!r} of optimize_hotp; {hint}")


def _pso_compiled(omega, eps6_bounds, tf_bounds, *, n_particles, iterations, rng,
                  w_start=0.8, w_end=0.4, c1=2.0, c2=2.0, v_max_fraction=0.2) -> PSOResult:
    """:func:`flexjoint._compiled.pso.pso_hotp_compiled` with the validation and result of
    ``pso``."""
    from flexjoint._compiled import pso as _kernels  # numba kernel, imported lazily (JIT cache)

    n, iters, w_start, w_end, c1, c2, vfrac = check_swarm(
        n_particles, iterations, 2, w_start=w_start, w_end=w_end, c1=c1, c2=c2,
        v_max_fraction=v_max_fraction)
    gen, seed = resolve_rng(rng)
    out = _kernels.pso_hotp_compiled(gen, omega, eps6_bounds=eps6_bounds, tf_bounds=tf_bounds,
                                     n_particles=n, iterations=iters, w_start=w_start,
                                     w_end=w_end, c1=c1, c2=c2, v_max_fraction=vfrac)
    if out["n_nan"] or not (np.isfinite(out["history"]).all()
                            and np.isfinite(out["best_position_history"]).all()):
        raise InvalidParameterError(
            f"the residual is not finite inside eps6_bounds={tuple(eps6_bounds)!r}, "
            f"tf_bounds={tuple(tf_bounds)!r} s (NaN/inf positions or costs: the box is too "
            "wide for float64); narrow the bounds, e.g. eps6_bounds=(0, 1), tf_bounds=(0.01, 5)"
        )
    return PSOResult(
        best_position=np.array([out["eps6"], out["t_f"]]), best_cost=out["residual_normalized"],
        history=out["history"], best_position_history=out["best_position_history"],
        n_evaluations=out["n_evaluations"], seed=seed, iterations=iters, n_particles=n,
        bounds=np.array([eps6_bounds, tf_bounds], dtype=float), positions=None,
        options={"w_start": w_start, "w_end": w_end, "c1": c1, "c2": c2,
                 "v_max_fraction": vfrac, "boundary": "clip+zero-velocity"},
    )


def hotp_objective(params: JointParams):
    """Swarm objective: ``x[:, 0] = ε6``, ``x[:, 1] = t_f`` [s] -> residual (corrected eq. 45)."""
    omega = params.omega

    def objective(x: np.ndarray) -> np.ndarray:
        # positions stay inside validated bounds (t_f >= LO > 0), so skip re-validation
        return _hotp_residual_unchecked(x[:, 0], x[:, 1], omega)

    return objective


@dataclass(frozen=True)
class HOTPOptimum:
    """Best HOTP found by :func:`optimize_hotp` (``history`` property: the best residual per
    iteration, Fig. 8a; ``to_dict()``: JSON-ready).

    Attributes
    ----------
    eps6 : float
        Optimal ε6 [-].
    t_f : float
        Optimal duration [s].
    residual_normalized : float
        Residual amplitude per unit move at the optimum [-].
    pso : PSOResult
        Full optimiser record (history for Fig. 8a, evaluations, seed).

    Parameters
    ----------
    eps6, t_f, residual_normalized, pso
        The attributes above (made by :func:`optimize_hotp`, not by hand).

    Examples
    --------
    >>> import flexjoint as fj
    >>> best = fj.optimize_hotp(fj.JointParams.paper(), rng=1, n_particles=20, iterations=30)
    >>> best.eps6, round(best.t_f, 3)         # an exact zero of the residual (errata)
    (0.0, 4.697)
    >>> bool(best.residual_normalized < 1e-6)
    True
    """

    eps6: float
    t_f: float
    residual_normalized: float
    pso: PSOResult

    @property
    def history(self) -> np.ndarray:
        """Best residual after initialisation and after each iteration [-]."""
        return self.pso.history

    def to_dict(self) -> dict:
        """``eps6``, ``tf_s`` [s], the residual, iterations, evaluations, seed, history.

        Returns
        -------
        dict
            ``eps6``, ``tf_s``, ``residual_amplitude_normalized``, ``iterations``,
            ``evaluations``, ``seed`` and ``history`` (JSON friendly).

        Examples
        --------
        >>> import flexjoint as fj
        >>> best = fj.optimize_hotp(fj.JointParams.paper(), rng=1, n_particles=20, iterations=30)
        >>> d = best.to_dict()
        >>> d["eps6"], round(d["tf_s"], 3), d["seed"]                     # t_f [s]
        (0.0, 4.697, 1)
        """
        return {
            "eps6": self.eps6,
            "tf_s": self.t_f,
            "residual_amplitude_normalized": self.residual_normalized,
            "iterations": self.pso.iterations,
            "evaluations": self.pso.n_evaluations,
            "seed": self.pso.seed,
            "history": self.pso.history.tolist(),
        }


def optimize_hotp(
    params: JointParams | None = None,
    *,
    eps6_bounds=(0.0, 1.0),
    tf_bounds=(TF_MIN_S, 5.0),
    n_particles: int = 50,
    iterations: int = 100,
    rng=None,
    record_positions: bool = False,
    backend: str = "compiled",
    **pso_options,
) -> HOTPOptimum:
    """Minimise the HOTP residual vibration (corrected eq. 45) over (ε6, t_f) by PSO.

    Parameters
    ----------
    params : JointParams, optional
        Plant (only ω = √(K/J_l) matters); default :meth:`JointParams.paper`.
    eps6_bounds : (float, float)
        Search interval of ε6 (paper: 0 <= ε6 <= 1; the HOTP is monotonic for ``|ε6| <= 10``).
    tf_bounds : (float, float)
        Search interval of t_f [s], LO > 0 (paper: 0 < t_f <= 5; default LO = TF_MIN_S).
    n_particles, iterations, rng, record_positions, **pso_options
        As for :func:`flexjoint.optimize.pso.pso` (w 0.8 -> 0.4, c1 = c2 = 2 by default);
        ``pso_options`` may be ``w_start``, ``w_end``, ``c1``, ``c2``, ``v_max_fraction``.
        Any other keyword raises :class:`~flexjoint.errors.UnknownKeywordError`.
    backend : {"compiled", "numpy"}
        ``"compiled"`` (default) runs the swarm in the numba kernel
        :func:`flexjoint._compiled.pso.pso_hotp_compiled` (~10x faster); ``"numpy"`` runs
        :func:`flexjoint.optimize.pso.pso` on :func:`hotp_objective`. Both draw the same random
        stream in the same order and apply the same updates, so they follow the same swarm
        path and return the same optimum (tested to 1e-12). ``record_positions=True`` needs
        the numpy path and uses it whatever ``backend`` says (same result).

    Returns
    -------
    HOTPOptimum
        ``eps6`` (dimensionless), ``t_f`` [s], ``residual_normalized`` (residual amplitude
        per unit move, dimensionless) and the optimiser record ``pso`` (history, seed,
        evaluations).

    Raises
    ------
    InvalidTypeError
        ``params`` is not a :class:`JointParams`; ``record_positions`` not a bool.
    InvalidParameterError
        Bounds not finite or ``LO >= HI``, ``tf_bounds`` LO <= 0 s, bad swarm settings,
        an unknown ``backend``, or a box so wide that the residual is not finite.
    UnknownKeywordError
        A keyword other than the PSO options (with the closest valid one).

    See Also
    --------
    flexjoint.HOTP : the plan the optimum parametrises.
    flexjoint.hotp_residual : the objective (corrected eq. 45).

    Notes
    -----
    The objective has exact zeros (global minima) at ε6 = 0 and t_f = 2 j_{2,n}/ω
    (:func:`flexjoint.analysis.vibration.quintic_zero_times`): for the paper's plant
    t_f = 2.9762 s and 4.6966 s inside (0, 5]. Which one PSO reports depends on the seed.

    Examples
    --------
    >>> import math
    >>> import flexjoint as fj
    >>> best = fj.optimize_hotp(fj.JointParams.paper(), rng=1)
    >>> round(best.t_f, 4) in (2.9762, 4.6966), best.residual_normalized < 1e-9
    (True, True)
    >>> plan = fj.HOTP(best.eps6, best.t_f, start=math.radians(5), end=math.radians(45))
    >>> best.pso.seed, best.pso.n_evaluations      # recorded with the result
    (1, 5050)
    """
    if params is None:
        params = JointParams.paper()
    if not isinstance(params, JointParams):
        raise InvalidTypeError(
            f"params must be a JointParams, got {type(params).__name__}; "
            "use flexjoint.JointParams.paper()"
        )
    e_lo, e_hi = check_bounds("eps6_bounds", eps6_bounds)
    t_lo, t_hi = check_bounds("tf_bounds", tf_bounds, unit="s")
    if t_lo <= 0.0:
        raise InvalidParameterError(
            f"tf_bounds LO must be > 0 s, got {t_lo!r} s; the duration must be positive "
            f"(e.g. LO = {TF_MIN_S})"
        )
    _check_pso_options(pso_options)
    if backend not in _BACKENDS:
        close = difflib.get_close_matches(str(backend), _BACKENDS, n=1)
        hint = f"did you mean {close[0]!r}? " if close else ""
        raise InvalidParameterError(
            f"backend must be one of {', '.join(map(repr, _BACKENDS))}, got {backend!r}; "
            f"{hint}(\"compiled\" is the default)"
        )
    if not isinstance(record_positions, (bool, np.bool_)):
        raise InvalidTypeError(
            f"record_positions must be True or False, got {type(record_positions).__name__} "
            f"{record_positions!r}"
        )
    if backend == "numpy" or record_positions:
        res = pso(hotp_objective(params), [(e_lo, e_hi), (t_lo, t_hi)],
                  n_particles=n_particles, iterations=iterations, rng=rng,
                  record_positions=bool(record_positions), **pso_options)
    else:
        res = _pso_compiled(params.omega, (e_lo, e_hi), (t_lo, t_hi), n_particles=n_particles,
                            iterations=iterations, rng=rng, **pso_options)
    eps6, tf = (float(v) for v in res.best_position)
    return HOTPOptimum(eps6=eps6, t_f=tf, residual_normalized=float(res.best_cost), pso=res)
