"""The Monte Carlo histogram figure (presentation.plotting.beyond.montecarlo_figure)."""

from __future__ import annotations

import numpy as np
import pytest

from flexjoint.presentation.plotting.beyond import montecarlo_figure, save_figure


def _hist(values, bins=30):
    v = np.asarray(values, dtype=float)
    lo, hi = float(v.min()), float(v.max())
    if hi <= lo:
        hi = lo + max(abs(lo), 1.0) * 1e-9
    c, e = np.histogram(v, bins=bins, range=(lo, hi))
    return {"edges": e.tolist(), "counts": c.tolist()}


@pytest.mark.slow
def test_figure_panels_constant_panels_and_distinct_ticks(tmp_path):
    """One row per controller, one panel per metric; an all-equal metric is one bar with its
    value written; tick labels of a narrow range get the digits that tell them apart; the
    figure is not registered with pyplot (nothing to close, no pyplot import needed)."""
    import matplotlib.pyplot as plt

    rng = np.random.default_rng(0)
    h = {"fixed-time": {"residual_rad": _hist(rng.uniform(0.04, 0.09, 50)),
                        "peak_torque_Nm": _hist(np.full(50, 263.193))},
         "finite-time": {"residual_rad": _hist(rng.uniform(0.02, 0.03, 50)),
                         "convergence_time_s": _hist(2.3790 + 1e-3 * rng.random(50))}}
    n_before = len(plt.get_fignums())
    fig = montecarlo_figure(h, title="t")
    assert len(plt.get_fignums()) == n_before
    axes = fig.axes
    assert len(axes) == 2 * 3
    texts = [t.get_text() for ax in axes for t in ax.texts]
    assert any("all 50 samples" in t and "263.193" in t for t in texts)
    assert sum("no finite values" in t for t in texts) == 2    # metrics a controller lacks
    fig.canvas.draw()
    conv = axes[3 + 1]                                          # finite-time, convergence
    labels = [t.get_text() for t in conv.get_xticklabels() if t.get_text()]
    assert len(labels) >= 2 and len(set(labels)) == len(labels), labels
    save_figure(fig, tmp_path / "h.png")
    assert (tmp_path / "h.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
