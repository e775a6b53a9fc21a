"""Helpers shared by tests and benchmarks (no pytest here: ``benchmarks/`` imports it).

* :func:`pack_study`: Monte Carlo samples packed into the reduce kernels' per-run arrays;
* :func:`study_problem`: ``B`` samples of the default Monte Carlo study, packed;
* :func:`direct_rows`: the comb rows of a study as the direct-sine rows of
  ``closed_loop.disturbance_eval``.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["pack_study", "study_problem", "direct_rows"]


def pack_study(cfg, nominal, reference, inputs):
    """The reduce kernels' per-run arrays of Monte Carlo samples (what the study packs):
    ``(plants (B,6), comb rows (B, 9+2m), step times (B,), y0 (B,5))``, the motor on the
    plan's start and the link at its static equilibrium there (``x0="on_reference"``)."""
    from flexjoint._compiled.study_kernels import pack_comb

    K = np.asarray(inputs["K"], dtype=float)
    B = K.size
    plants = np.empty((B, 6))
    for j, name in enumerate(("K", "J_m", "J_l", "Mgl")):
        plants[:, j] = inputs[name]
    plants[:, 4] = nominal.K
    plants[:, 5] = nominal.J_m
    m = cfg.noise_components
    step = np.asarray(inputs["step_amplitude_Nm"], dtype=float)
    dists = pack_comb(step, inputs["step_time_s"], cfg.sin_amplitude,
                      inputs["sin_frequency_rad_s"], inputs["sin_phase_rad"],
                      cfg.noise_rms * math.sqrt(2.0 / m),
                      2 * math.pi * np.linspace(*cfg.noise_band, m), inputs["noise_phases_rad"])
    step_times = np.where(step != 0.0, np.asarray(inputs["step_time_s"], dtype=float), math.inf)
    th0 = float(reference.evaluate(np.asarray(0.0), order=0)[0])
    g = plants[:, 3] / plants[:, 0]
    eta = np.full(B, th0)
    for _ in range(50):                        # η + g sin η = ϑ (Newton)
        eta = eta - (eta + g * np.sin(eta) - th0) / (1.0 + g * np.cos(eta))
    y0 = np.zeros((B, 5))
    y0[:, 2] = th0
    y0[:, 0] = eta
    return plants, dists, step_times, y0


def direct_rows(dists):
    """The comb rows as the direct-sine rows of ``closed_loop.disturbance_eval`` (the same
    frequencies ``ω_0 + k Δω`` and phases ``atan2(sin φ_k, cos φ_k)`` as the comb's)."""
    B = dists.shape[0]
    m = int(dists[0, 8])
    D = np.zeros((B, 2 + 3 * (1 + m)))
    D[:, :5] = dists[:, :5]
    for k in range(m):
        D[:, 5 + 3 * k] = dists[:, 5]
        D[:, 6 + 3 * k] = dists[:, 6] + k * dists[:, 7]
        D[:, 7 + 3 * k] = np.arctan2(dists[:, 9 + m + k], dists[:, 9 + k])
    return D


def study_problem(B: int, law: str, seed: int, t_end: float) -> dict:
    """``B`` Monte Carlo samples (generator seed ``seed``) of the default study over
    ``t_end`` s (paper plant ±20 %, its disturbances, the default plan) with the default
    controller ``law``, packed for the reduce kernels: ``plants, refc, refs, gains, dists,
    step_times, y0, t_f, tol``."""
    from flexjoint.models.params import JointParams
    from flexjoint.simulation.backends.compiled import pack_controller, pack_reference
    from flexjoint.studies import montecarlo as mc

    cfg = mc.MonteCarloConfig(t_end=t_end)
    nominal = JointParams.paper()
    ref = mc.default_reference()
    inputs = mc.sample_inputs(cfg, nominal, np.random.default_rng(seed), B)
    plants, dists, step_times, y0 = pack_study(cfg, nominal, ref, inputs)
    refc, refs = pack_reference(ref)
    gains = pack_controller(mc.default_controllers()[law])
    return dict(plants=plants, refc=refc, refs=refs, gains=gains, dists=dists,
                step_times=step_times, y0=y0, t_f=float(ref.t_f), tol=cfg.tol)
