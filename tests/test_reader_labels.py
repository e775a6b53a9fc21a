"""What a reader sees is a label, not a key (issue 24): the report's Monte Carlo table, the
sweep figures' axes and the arm figures' deflection sign."""

from __future__ import annotations

import numpy as np
import pytest

from flexjoint import vocabulary
from flexjoint.presentation import report
from flexjoint.presentation.plotting import studies
from flexjoint.simulation.reduce import METRICS


@pytest.mark.parametrize("metric", sorted(METRICS))
def test_every_reduced_metric_has_a_readable_label_with_its_unit(metric):
    label = report._mc_metric_label(metric)
    assert metric not in label and "[?]" not in label, label
    assert label.endswith("]") and "[" in label, label


@pytest.mark.parametrize("key", ["plant.J_l", "Jl", "plant.K", "controller.Ts"])
def test_sweep_axis_labels_name_the_concept_its_sweep_key_and_unit(key):
    c = vocabulary.by_sweep(key) if "." not in key else vocabulary.by_toml(key)
    label = studies._axis_label(key, {})
    assert "." not in label.split(" [")[0], label       # no internal "plant.J_l"
    assert f" {c.sweep_key} [{c.unit}]" in label, label
    assert label.startswith(c.help.split(" (")[0]), label


def test_arm_figure_draws_the_deflection_as_link_minus_motor():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from flexjoint.presentation.plotting.arms import arm_result_figure

    t = np.linspace(0.0, 1.0, 11)
    q = np.stack([np.sin(t), 0.5 * t], axis=1)
    theta = q + np.stack([0.01 * t, -0.02 * t], axis=1)    # motor ahead on joint 1
    fig = arm_result_figure(t, q, q, theta - q, np.zeros_like(q))   # callers pass θ − q
    try:
        for j in range(2):
            ax = fig.get_axes()[2 + j]                       # row 1: deflections
            (line,) = ax.get_lines()
            np.testing.assert_allclose(line.get_ydata(), np.degrees(q[:, j] - theta[:, j]))
            assert ax.get_ylabel() == "deflection q − θ [deg]"
    finally:
        plt.close(fig)
