"""Figs. 3-4: the nonlinear function f_e1 of eq. 50 and its derivative (eq. 51)."""

from __future__ import annotations

import numpy as np

from flexjoint.experiments.reproduction._context import BuildContext
from flexjoint.experiments.reproduction.data import FigureData

__all__ = ["build_fig03_fe1", "build_fig04_fe1_derivative", "summarise_fe1"]

_SOURCE = "flexjoint.FixedTimeNTSMC.fe1_value / fe1_derivative (fe1='c1' and 'literal')"


def _grid() -> np.ndarray:
    return np.linspace(-1.0, 1.0, 801)


def build_fig03_fe1(ctx: BuildContext) -> FigureData:
    """Fig. 3: f_e1(e1), C¹-corrected and as printed."""
    c1, lit = ctx.fixed_time(1.0, "c1"), ctx.fixed_time(1.0, "literal")
    e1 = _grid()
    ctx.sources["fig03_fe1"] = _SOURCE
    return FigureData(
        "fig03_fe1", "Nonlinear function f_e1 (eq. 50)", "Figure 3",
        {"": {"e1_rad": e1, "fe1_corrected": c1.fe1_value(e1),
              "fe1_literal_eq50": lit.fe1_value(e1)}},
        {"alpha": ctx.config.alpha, "xi": ctx.config.xi})


def build_fig04_fe1_derivative(ctx: BuildContext) -> FigureData:
    """Fig. 4: ∂f_e1/∂e1, C¹-corrected and as printed."""
    c1, lit = ctx.fixed_time(1.0, "c1"), ctx.fixed_time(1.0, "literal")
    e1 = _grid()
    ctx.sources["fig04_fe1_derivative"] = _SOURCE
    return FigureData(
        "fig04_fe1_derivative", "Derivative df_e1/de1 (eq. 51 divided by e2)", "Figure 4",
        {"": {"e1_rad": e1, "dfe1_de1_corrected": c1.fe1_derivative(e1),
              "dfe1_de1_literal_eq51": lit.fe1_derivative(e1)}},
        {"alpha": ctx.config.alpha, "xi": ctx.config.xi})


def summarise_fe1(ctx: BuildContext) -> None:
    """``summary["fe1"]``: the jumps of eq. 50 at |e1| = ξ (printed vs corrected)."""
    c1, lit = ctx.fixed_time(1.0, "c1"), ctx.fixed_time(1.0, "literal")
    xi = ctx.config.xi
    above = np.nextafter(xi, 2.0)
    ctx.summary["fe1"] = {
        "alpha": ctx.config.alpha, "xi_rad": xi,
        "jump_at_xi_literal": float(abs(lit.fe1_value(above) - lit.fe1_value(xi))),
        "jump_at_xi_corrected": float(abs(c1.fe1_value(above) - c1.fe1_value(xi))),
        "slope_jump_at_xi_corrected": float(abs(c1.fe1_derivative(above)
                                                - c1.fe1_derivative(xi))),
        "slope_at_0_corrected": float(c1.fe1_derivative(0.0)),
        "slope_at_0_literal": float(lit.fe1_derivative(0.0)),
    }
