"""``flexjoint reproduce`` on the compiled kernels gives the numbers of the numpy backends.

The reproduction runs its tracking simulations on ``"rk4-zoh-compiled"`` (default) instead of
the numpy ``"rk4-zoh"``. The reference here is the numpy backend run scenario by scenario.
(A numpy run of the four scenarios *batched* in one call is not a bit-exact reference for the
finite-time law: numpy's vectorised ``pow`` on arrays may differ by an ulp from its scalar
``pow``, and the chattering finite-time loop magnifies that after ~2.5 s. The compiled batch
equals the single runs exactly, see tests/test_kernels.py.)
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexjoint import HOTP, JointParams, simulate
from flexjoint.errors import InvalidTypeError
from flexjoint.experiments import reproduction as rp

P = JointParams.paper()


@pytest.fixture(scope="module")
def quick_runs():
    cfg = rp.ReproductionConfig(quick=True, n_sweep=2, pso_iterations=2)
    return cfg, rp.run_reproduction(cfg)


def test_reproduce_uses_the_compiled_backend(quick_runs):
    _, data = quick_runs
    ic = data.summary["integrator_check"]
    assert ic["primary"] == "rk4-zoh" and ic["primary_backend"] == "rk4-zoh-compiled"
    assert "rk4-zoh-compiled" in data.sources["tracking"]


@pytest.mark.slow
def test_reproduce_tracking_columns_equal_numpy_single_runs(quick_runs):
    """The report's batched compiled runs equal single runs: the compiled kernel alone bit for
    bit (<= 1e-9), and the numpy rk4-zoh to rounding before the finite-time loop chatters.

    After convergence the sampled finite-time loop chatters and amplifies 1-ulp differences
    (numpy's vectorised ``pow`` vs the kernels' libm ``pow``) to a few 1e-3 deg (the chattering
    is chaotic; its envelope is ~0.03 deg); there the numpy run is compared at 1e-2 deg."""
    cfg, data = quick_runs
    etaf = math.radians(cfg.eta_f_deg)
    kw = {"t_span": (0.0, cfg.t_end_s), "dt": cfg.dt_s}
    for key, (eta0, T_s) in rp.SCENARIOS.items():
        ref = HOTP(rp.PAPER_EQ58_EPS6, rp.PAPER_OPT_TF_S, math.radians(eta0), etaf)
        cols = data.figures[key].tables[""]
        for lab, ctrl in (("fixed", cfg.fixed_time(T_s, "c1", [])),
                          ("finite", cfg.finite_time())):
            ctrl = ctrl.with_sample_time(cfg.dt_s)      # the reproduction samples every dt
            c = simulate(P, ctrl, ref, solver="rk4-zoh-compiled", **kw)
            np.testing.assert_allclose(cols[f"e1_deg_{lab}"], np.degrees(c.e1), rtol=0,
                                       atol=1e-9)
            np.testing.assert_allclose(cols[f"tau_Nm_{lab}"], c.tau, rtol=0, atol=1e-9)
            np.testing.assert_allclose(cols[f"s_rad_s_{lab}"], c.s, rtol=0, atol=1e-9)
            r = simulate(P, ctrl, ref, solver="rk4-zoh", **kw)
            early = r.t < (2.0 if lab == "finite" else cfg.t_end_s + 1)
            np.testing.assert_allclose(cols[f"e1_deg_{lab}"][early], np.degrees(r.e1[early]),
                                       rtol=0, atol=1e-9)
            np.testing.assert_allclose(cols[f"e1_deg_{lab}"], np.degrees(r.e1), rtol=0,
                                       atol=1e-2)


@pytest.mark.slow
def test_reproduce_numpy_path_selectable_and_summary_equal(quick_runs):
    """compiled=False runs the numpy backends; the fixed-time results agree to rounding."""
    cfg, fast = quick_runs
    slow = rp.run_reproduction(cfg, compiled=False)
    assert slow.summary["integrator_check"]["primary_backend"] == "rk4-zoh"
    for key in rp.SCENARIOS:
        a, b = fast.summary["tracking"][key]["fixed"], slow.summary["tracking"][key]["fixed"]
        for name, v in a.items():
            w = b[name]
            if v is None or w is None or not math.isfinite(v):
                assert v == w or (v != v and w != w), name
            else:
                assert abs(v - w) <= 1e-9, (key, name, v, w)
    f, s = fast.summary["fixed_time_property"], slow.summary["fixed_time_property"]
    np.testing.assert_allclose(np.array(f["t_conv_fixed_s"], float),
                               np.array(s["t_conv_fixed_s"], float), rtol=0, atol=1e-9)
    with pytest.raises(InvalidTypeError, match="compiled"):
        rp.run_reproduction(cfg, compiled="yes")
