"""Global-best particle swarm optimisation (paper section 3.2): the public home of the swarm.

The implementation is :mod:`flexjoint._pso` (a foundation module that needs nothing but numpy
and :mod:`flexjoint.errors`, so that :mod:`flexjoint.analysis` can run a swarm without
importing :mod:`flexjoint.optimize`, which itself builds on the analysis: issue 22).
"""

from flexjoint._pso import PSOResult, pso, resolve_rng

__all__ = ["PSOResult", "pso", "resolve_rng"]
