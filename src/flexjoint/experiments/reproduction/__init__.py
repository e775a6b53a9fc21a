"""Everything behind ``flexjoint reproduce``: the paper's simulation figures as data.

:func:`run_reproduction` computes, without any I/O, the data of every simulation figure
of Guan et al. (Figs. 3-12), the fixed-time property sweep (convergence time versus
initial error for both controllers, with the derived bound), the scalar results the
report quotes, and the claims table (paper value beside the flexjoint value, with a
verdict). The presentation layer (:mod:`flexjoint.presentation.plotting.paper`,
:mod:`flexjoint.presentation.report`, ``flexjoint.cli.reproduce``) turns the returned
:class:`ReproductionData` into files.

Layout: one builder per figure (:data:`FIGURE_BUILDERS`; modules ``fe1`` (Figs. 3-4),
``plans`` (5-7), ``pso`` (8), ``tracking`` (9-12), ``fixed_time_property``), summary
builders beside them, and :mod:`~flexjoint.experiments.reproduction.claims` (the verdicts,
computed from the summary only). ``ReproductionData.sources`` records which library
function produced each piece.

Simulation choices (recorded in the summary): Figs. 9-12 start the plant at rest at 0 rad,
so the initial tracking error is e1(0) = η0 (the paper's "initial value of the
trajectory"); the other reading (starting on the reference) is simulated too and quoted
where a verdict depends on it. The fixed-time property sweep keeps the reference
(5° → 45°) and varies only e1(0). The tracking runs use the sampled-control RK4
(``rk4-zoh``: a 2 kHz digital controller at the default step) and are cross-checked with
the RK4 that evaluates the control law inside its stages; the convergence times agree to a
few steps. Both run on the compiled kernels (``"rk4-zoh-compiled"``, ``"rk4-compiled"``;
``compiled=False`` selects the numpy backends). "Converged" means ``|e1| < tol_e1_rad``
(``|e2| < tol_e2_rad_s``) from then on (the paper states no tolerance).

Conventions: SI units and radians throughout; degrees appear only in column names
ending in ``_deg``. The only randomness is the PSO, seeded by ``config.seed``.
"""

from __future__ import annotations

from flexjoint.experiments.reproduction.claims import AT_TOL_S, build_claims
from flexjoint.experiments.reproduction.config import (
    FIGURE_KEYS,
    PAPER_EQ58_EPS6,
    PAPER_OPT_EPS6,
    PAPER_OPT_TF_S,
    SCENARIOS,
    ReproductionConfig,
)
from flexjoint.experiments.reproduction.data import (
    VERDICTS,
    Claim,
    FigureData,
    ReproductionData,
)
from flexjoint.experiments.reproduction.run import FIGURE_BUILDERS, run_reproduction

__all__ = [
    "ReproductionConfig",
    "FigureData",
    "Claim",
    "ReproductionData",
    "run_reproduction",
    "build_claims",
    "FIGURE_KEYS",
    "FIGURE_BUILDERS",
    "SCENARIOS",
    "VERDICTS",
    "AT_TOL_S",
    "PAPER_OPT_EPS6",
    "PAPER_OPT_TF_S",
    "PAPER_EQ58_EPS6",
]
