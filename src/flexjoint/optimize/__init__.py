"""Optimisers: global-best PSO (section 3.2) and the HOTP residual-vibration optimum."""

from flexjoint.optimize.hotp import TF_MIN_S, HOTPOptimum, hotp_objective, optimize_hotp
from flexjoint.optimize.pso import PSOResult, pso, resolve_rng

__all__ = ["pso", "PSOResult", "resolve_rng", "optimize_hotp", "HOTPOptimum", "hotp_objective",
           "TF_MIN_S"]
