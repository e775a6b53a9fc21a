"""Result containers of a reproduction run (no computation, no I/O)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flexjoint.experiments.reproduction.config import ReproductionConfig
from flexjoint.models.params import JointParams

__all__ = ["FigureData", "Claim", "ReproductionData", "VERDICTS"]

#: the verdicts a claim can have
VERDICTS = ("reproduced", "differs", "cannot be checked")


@dataclass(frozen=True)
class FigureData:
    """The data behind one figure: named tables of equal-length columns.

    ``tables`` maps a table name to ``{column: 1-D array}``; each table becomes one CSV
    file (``<key>.csv`` for the table named ``""``, ``<key>_<name>.csv`` otherwise).
    Column names carry their unit (``t_s``, ``..._deg``, ``..._rad_s``).
    """

    key: str
    title: str
    paper_ref: str
    tables: dict[str, dict[str, np.ndarray]]
    meta: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Claim:
    """One quantitative statement of the paper beside what flexjoint measures.

    ``verdict`` is ``"reproduced"``, ``"differs"`` or ``"cannot be checked"``; ``detail``
    says by how much and why.
    """

    id: str
    where: str
    claim: str
    paper: str
    flexjoint: str
    verdict: str
    detail: str = ""

    def to_dict(self) -> dict[str, str]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class ReproductionData:
    """Everything :func:`~flexjoint.experiments.reproduction.run_reproduction` computed.

    Attributes
    ----------
    config : ReproductionConfig
    params : JointParams
    figures : dict key -> FigureData, in :data:`FIGURE_KEYS` order
    summary : dict
        Every number the report quotes (JSON-ready; ``None`` = "not reached").
    claims : list of Claim
    sources : dict
        Which library function produced each piece.
    timings_s : dict
        Wall time per stage [s].
    """

    config: ReproductionConfig
    params: JointParams
    figures: dict[str, FigureData]
    summary: dict[str, Any]
    claims: list[Claim]
    sources: dict[str, str]
    timings_s: dict[str, float]

    def to_dict(self) -> dict[str, Any]:
        return {
            "config": self.config.to_dict(),
            "params": self.params.to_dict(),
            "summary": self.summary,
            "claims": [c.to_dict() for c in self.claims],
            "sources": dict(self.sources),
            "timings_s": dict(self.timings_s),
        }
