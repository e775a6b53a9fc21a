"""PSO of the HOTP residual vibration over (ε6, t_f) (paper section 3.2, eq. 48, Fig. 8a)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InvalidTypeError, check_bounds
from ..params import JointParams
from ..vibration import _hotp_residual_unchecked
from .pso import PSOResult, pso

__all__ = ["TF_MIN_S", "HOTPOptimum", "optimize_hotp", "hotp_objective"]

#: default positive lower bound of t_f [s]: the paper's bound 0 < t_f <= 5 is open at 0;
#: the residual tends to 1 (per unit move) as t_f -> 0, so this bound is never active.
TF_MIN_S = 0.01


def hotp_objective(params: JointParams):
    """Swarm objective: ``x[:, 0] = ε6``, ``x[:, 1] = t_f`` [s] -> residual (corrected eq. 45)."""
    omega = params.omega

    def objective(x: np.ndarray) -> np.ndarray:
        # positions stay inside validated bounds (t_f >= LO > 0), so skip re-validation
        return _hotp_residual_unchecked(x[:, 0], x[:, 1], omega)

    return objective


@dataclass(frozen=True)
class HOTPOptimum:
    """Best HOTP found by :func:`optimize_hotp`.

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
    **pso_options,
) -> HOTPOptimum:
    """Minimise the HOTP residual vibration (corrected eq. 45) over (ε6, t_f) by PSO.

    Parameters
    ----------
    params : JointParams, optional
        Plant (only ω = √(K/J_l) matters); default :meth:`JointParams.paper`.
    eps6_bounds : (float, float)
        Search interval of ε6 (paper: 0 <= ε6 <= 1; the HOTP is monotonic for |ε6| <= 10).
    tf_bounds : (float, float)
        Search interval of t_f [s], LO > 0 (paper: 0 < t_f <= 5; default LO = TF_MIN_S).
    n_particles, iterations, rng, record_positions, **pso_options
        Passed to :func:`flexjoint.optimize.pso.pso` (w 0.8 -> 0.4, c1 = c2 = 2 by default).

    Notes
    -----
    The objective has exact zeros (global minima) at ε6 = 0 and t_f = 2 j_{2,n}/ω
    (:func:`flexjoint.vibration.quintic_zero_times`): for the paper's plant
    t_f = 2.9762 s and 4.6966 s inside (0, 5]. Which one PSO reports depends on the seed.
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
        from ..errors import InvalidParameterError

        raise InvalidParameterError(
            f"tf_bounds LO must be > 0 s, got {t_lo!r} s; the duration must be positive "
            f"(e.g. LO = {TF_MIN_S})"
        )
    res = pso(hotp_objective(params), [(e_lo, e_hi), (t_lo, t_hi)], n_particles=n_particles,
              iterations=iterations, rng=rng, record_positions=record_positions, **pso_options)
    eps6, tf = (float(v) for v in res.best_position)
    return HOTPOptimum(eps6=eps6, t_f=tf, residual_normalized=float(res.best_cost), pso=res)
