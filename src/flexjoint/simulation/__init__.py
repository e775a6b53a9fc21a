"""Simulation: the one driver, its problem/result types and its integration backends.

* :func:`simulate` (:mod:`.driver`) — the one entry point (1..n joints, one run or a batch);
* :class:`SimulationProblem`, :class:`SolverOptions`, :func:`build_problem` (:mod:`.problem`);
* :class:`SimulationResult`, :class:`Status` (:mod:`.result`);
* :class:`Backend`, :func:`register_backend`, :func:`available_backends` (:mod:`.registry`);
* the backends (:mod:`.backends`): a batch is :func:`simulate` with sequences.
"""

from flexjoint.simulation.driver import build_result, simulate
from flexjoint.simulation.problem import (
    FEEDFORWARD,
    INITIAL_CONDITIONS,
    SimulationProblem,
    SolverOptions,
    build_problem,
    static_link_angle,
)
from flexjoint.simulation.registry import (
    AUTO_ORDER,
    Backend,
    available_backends,
    get_backend,
    register_backend,
    select_backend,
    unregister_backend,
)
from flexjoint.simulation.result import STATUS_MESSAGES, SimulationResult, Status

__all__ = [
    "simulate",
    "build_result",
    "SimulationProblem",
    "SolverOptions",
    "build_problem",
    "SimulationResult",
    "Status",
    "STATUS_MESSAGES",
    "Backend",
    "register_backend",
    "unregister_backend",
    "available_backends",
    "get_backend",
    "select_backend",
    "AUTO_ORDER",
    "FEEDFORWARD",
    "INITIAL_CONDITIONS",
    "static_link_angle",
]
