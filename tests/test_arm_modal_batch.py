"""The batched modal estimate in a motor PD loop (the PSO planners' cost): mode matching
without the matched matrices, chunked batches, links shared by stiffness-scaled arms."""

from __future__ import annotations

import numpy as np
import pytest

from flexjoint.analysis import arm_vibration as av
from flexjoint.models.arm import ElasticJointArm, perturbed_arm
from flexjoint.optimize.arm_problem import ArmMove
from flexjoint.trajectories.polynomial import HOTP

pytest.importorskip("pinocchio")


@pytest.fixture(scope="module")
def planar2():
    return ElasticJointArm.from_robot("planar2")


def _plans(move, n_plans, seed=5):
    from flexjoint.optimize.arm_pso import _static_plan

    rng = np.random.default_rng(seed)
    n = move.n_joints
    out = []
    for _ in range(n_plans):
        eps, tfs = rng.uniform(-10.0, 10.0, n), rng.uniform(1.0, 1.5, n)
        out.append(_static_plan(move, [HOTP(float(eps[j]), float(tfs[j]), float(move.start[j]),
                                            float(move.goal[j])) for j in range(n)], "t", {}))
    return out


def _path_matrices(planar2, deg=(60.0, -30.0), panels=6):
    move = ArmMove(planar2, np.zeros(2), np.radians(deg))
    plan = _plans(move, 1)[0]
    lp, mref, ff, _dur = av._plan_parts(plan)
    kp, kd = av._loop_gains("pd-feedforward", planar2)
    t, a, h, qs, th = av._loop_nodes(planar2, lp, mref, ff, float(lp.t_f), panels)
    A, Minv, _ = av._loop_state_matrices(planar2, qs[0], kp, kd)
    return A, Minv


def test_matched_modes_decompose_the_matrices_and_are_transported_along_the_path(planar2):
    """Independent properties of the matching: ``V diag(λ) W = A``, ``W V = I`` at every
    node, the gauge ``w_k(j+1) · v_k(j) = 1`` and the modes continuous (eigenvalues within
    a small step of the next node's)."""
    A, _ = _path_matrices(planar2)
    lam, V, W = av._matched_modes(A)
    scale = np.abs(A).max()
    np.testing.assert_allclose(np.einsum("mik,mk,mkj->mij", V, lam, W), A,
                               atol=1e-9 * scale)
    np.testing.assert_allclose(W @ V, np.broadcast_to(np.eye(A.shape[1]), A.shape),
                               atol=1e-9)
    gauge = np.einsum("mki,mik->mk", W[1:], V[:-1])
    np.testing.assert_allclose(gauge, 1.0, atol=1e-12)
    step = np.abs(np.diff(lam, axis=0)).max(axis=0)
    gaps = np.abs(lam[-1][:, None] - lam[-1][None, :]) + np.diag(np.full(lam.shape[1], np.inf))
    assert np.all(step < 0.1 * gaps.min(axis=1))


def test_matching_recovers_the_modes_from_shuffled_raw_eigenpairs(planar2):
    """LAPACK's raw order permuted at every node but the last (which defines the modes):
    the matched eigenpairs, and the compact form the batch uses (``c W0[P] · u`` and the
    first/last node's matrices), are those of the unshuffled pairs."""
    A, Minv = _path_matrices(planar2)
    lam0, V0 = np.linalg.eig(A)
    ref = av._match_batch(lam0[None], V0[None])
    rng = np.random.default_rng(1)
    perm = np.array([rng.permutation(A.shape[1]) for _ in range(A.shape[0])])
    perm[-1] = np.arange(A.shape[1])
    lam_s = np.take_along_axis(lam0, perm, axis=1)
    V_s = np.take_along_axis(V0, perm[:, None, :], axis=2)
    got = av._match_batch(lam_s[None], V_s[None])
    for r, g in zip(ref, got, strict=True):
        np.testing.assert_allclose(g, r, rtol=1e-12, atol=1e-12 * np.abs(r).max())
    W0 = np.linalg.inv(V_s)[None]
    lam, P, c = av._match_order(lam_s[None], V_s[None], W0)
    assert P is not None
    u = np.random.default_rng(2).standard_normal((A.shape[0], A.shape[1] // 2))
    y = np.take_along_axis(np.einsum("gmki,mi->gmk", W0[..., A.shape[1] // 2:], u), P,
                           axis=2) * c
    full = np.einsum("mki,mi->mk", ref[2][0][..., A.shape[1] // 2:], u)
    np.testing.assert_allclose(y[0], full, rtol=1e-11, atol=1e-12 * np.abs(full).max())


def test_chunked_batches_equal_one_batch(planar2, monkeypatch):
    """Plans split into chunks (one plan per chunk) give the same bounds and contributions
    as one stacked batch: the chunks change the memory, not the arithmetic."""
    move = ArmMove(planar2, np.zeros(2), np.radians([50.0, -20.0]))
    plans = _plans(move, 3)
    arms = [planar2, perturbed_arm(planar2, stiffness_scale=0.8),
            perturbed_arm(planar2, payload_scale=1.5)]
    kw = dict(model=planar2, loop="pd-feedforward", panels_per_segment=8, contributions=True)
    one, c_one = av.modal_bounds(arms, plans, **kw)
    monkeypatch.setattr(av, "_BATCH_ENTRIES", 1)
    many, c_many = av.modal_bounds(arms, plans, **kw)
    np.testing.assert_allclose(many, one, rtol=1e-13)
    for row_a, row_b in zip(c_one, c_many, strict=True):
        for a, b in zip(row_a, row_b, strict=True):
            np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-15)


def test_shared_links_cache_equals_fresh_matrices(planar2):
    """The state matrices of a stiffness-scaled arm from the nominal arm's cached ``M`` and
    ``G`` (same links object) equal the ones computed afresh."""
    q = np.radians([[10.0, -5.0], [40.0, 20.0], [60.0, -30.0]])
    kp, kd = av._loop_gains("pd-feedforward", planar2)
    soft = perturbed_arm(planar2, stiffness_scale=0.8)
    assert soft.links is planar2.links
    cache: dict = {}
    av._loop_state_matrices(planar2, q, kp, kd, links_cache=cache)
    got = av._loop_state_matrices(soft, q, kp, kd, links_cache=cache)
    ref = av._loop_state_matrices(soft, q, kp, kd)
    for g, r in zip(got, ref, strict=True):
        np.testing.assert_array_equal(g, r)


def test_urdf_mass_matrix_is_symmetric_from_pinocchio_upper_triangle():
    """URDFLinks' mass matrix: the CRBA's upper triangle mirrored (exactly symmetric, equal to
    triu(M) + triu(M, 1)ᵀ)."""
    import importlib.resources

    from flexjoint.models.links import URDFLinks

    links = URDFLinks(importlib.resources.files("flexjoint") / "data" / "robots" / "ur5.urdf")
    q = np.array([0.3, -0.7, 1.1, 0.2, -0.4, 0.9])
    raw = np.array(links._pin.crba(links.model, links.data, q))
    M = links.mass_matrix(q)
    np.testing.assert_array_equal(M, M.T)
    np.testing.assert_array_equal(M, np.triu(raw) + np.triu(raw, 1).T)


def test_pso_verify_runs_the_ideal_motor_check_for_closed_form_links_only(planar2):
    """The verdict's informative ideal-motor simulation: run on closed-form links, noted as
    not run on URDF links (where it is slow); the closed-loop verdict is there on both."""
    import importlib.resources

    from flexjoint.models.links import URDFLinks
    from flexjoint.optimize.arm_problem import plan_quintic
    from flexjoint.optimize.arm_pso import _verify

    urdf = importlib.resources.files("flexjoint") / "data" / "robots" / "planar2.urdf"
    for arm, closed_form in ((planar2, True),
                             (planar2.replace(links=URDFLinks(urdf)), False)):
        move = ArmMove(arm, np.zeros(2), np.radians([30.0, -10.0]),
                       controller="pd-feedforward")
        row = _verify(move, plan_quintic(move), [("nominal", 1.0, 1.0)],
                      controller="pd-feedforward", loop="pd-feedforward")["nominal"]
        assert np.isfinite(row["simulated_rad"]) and row["simulated_rad"] > 0.0
        assert ("ideal_motor_rad" in row) is closed_form
        assert ("ideal_motor_message" in row) is not closed_form
