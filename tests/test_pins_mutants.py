"""Tests that kill the survivors of the mutation trial (tools/mutation_trial.py, docs/testing.md).

Each test names the mutant it kills; each compares against an independent reference (the
other backend's implementation of the same rule, a mirror symmetry, a closed form), not a
number copied from the code.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import flexjoint as fj
from flexjoint.errors import DoubtfulSettingWarning, SimulationDivergedError
from flexjoint.simulation import simulate

P = fj.JointParams.paper()


def _fixed():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        return fj.FixedTimeNTSMC(sample_time=0.0)


def _failure(solver, goal_deg, bound):
    ref = fj.HOTP(4.2146e-3, 1.0, 0.0, math.radians(goal_deg))
    with pytest.raises(SimulationDivergedError) as info:
        simulate(P, _fixed(), ref, (0.0, 1.5), dt=1e-3, solver=solver, max_abs_state=bound)
    return info.value


@pytest.mark.parametrize("goal_deg", [45.0, -45.0])
def test_compiled_state_bound_is_on_the_magnitude_like_the_numpy_guard(goal_deg):
    """A move to ±45° with ``max_abs_state`` 0.5 rad: the angles pass the bound on the way,
    upwards or downwards. The compiled RK4 stops where the numpy RK4 (its own guard,
    ``|y| > max_abs_state``) stops, and the two directions stop at the same time (mirror
    symmetry of the plant and the law: ``sin`` and the signed powers are odd).
    Mutant killed: ``cl-check-abs`` (the compiled guard ``v > bound`` without ``abs``: a
    state running negative is never out of bound)."""
    numpy_err = _failure("rk4", goal_deg, 0.5)
    compiled = _failure("rk4-compiled", goal_deg, 0.5)
    assert numpy_err.time is not None
    assert compiled.time == pytest.approx(numpy_err.time, abs=1.5e-3)
    mirror = _failure("rk4-compiled", -goal_deg, 0.5)
    assert compiled.time == pytest.approx(mirror.time, abs=1e-12)
    assert np.isfinite(compiled.time) and 0.0 < compiled.time < 1.5
