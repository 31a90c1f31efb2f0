"""Projective iterative factorization (paper 001) through the Python API."""
import numpy as np
import pytest

import subsfm


def _scene(m=10, n=15, noise=0.0, seed=3, slow=False):
    return subsfm.scene_projective(n, m, slowly_varying=slow, noise_px=noise, seed=seed)


def _subspace_distance(A, B):
    """Frobenius distance of B's orthonormal rows from A's row space."""
    C = B - (B @ A.T) @ A
    return np.linalg.norm(C)


def test_noise_free_recovery():
    u, P, X = _scene()
    r = subsfm.projective(u)
    assert r.converged and r.status == 0
    assert r.sigma_hat < 1e-8
    assert r.P.shape == (10, 3, 4) and r.X.shape == (4, 15) and r.depths.shape == (10, 15)
    assert len(r.history) == r.iterations and r.history[-1] == r.proximity
    rms, M, Xf = subsfm.euclidean_fit(r.X, X)
    assert rms < 1e-6
    assert subsfm.projective_invariant(r.X) == pytest.approx(subsfm.projective_invariant(X), rel=1e-8)
    # lambda_ij (u_ij, 1) = P_i X_j
    uh = np.concatenate([u, np.ones((10, 15, 1))], axis=2) * r.depths[:, :, None]
    np.testing.assert_allclose(np.einsum("irc,cj->ijr", r.P, r.X), uh, atol=1e-8)


def test_noisy_sigma_hat_and_input_untouched():
    u, _, _ = _scene(noise=1.0, seed=5)
    keep = u.copy()
    r = subsfm.projective(u)
    assert 0.7 < r.sigma_hat < 1.4
    assert np.array_equal(u, keep)


def test_dual_equals_primal_and_kinetic():
    u, _, X = _scene(noise=0.5, seed=7)
    p = subsfm.projective(u)
    d = subsfm.projective(u, dual=True)
    assert _subspace_distance(p.X, d.X) < 1e-9
    np.testing.assert_allclose(p.depths, d.depths, atol=1e-9)
    k = subsfm.projective(u, kinetic=True)
    np.testing.assert_allclose(k.depths[0], 1.0, atol=1e-12)
    assert abs(k.sigma_hat - p.sigma_hat) < 0.05 * p.sigma_hat


def test_affine_and_permutation_invariance():
    u, _, _ = _scene(noise=0.5, seed=9)
    rng = np.random.default_rng(0)
    perm = rng.permutation(15)
    u2 = u[:, perm, :].copy()
    for i in range(u.shape[0]):
        A = np.eye(2) + 0.3 * rng.normal(size=(2, 2))
        u2[i] = u2[i] @ A.T + rng.normal(size=2) * 50
    a = subsfm.projective(u)
    b = subsfm.projective(u2)
    Xb = np.empty_like(b.X)
    Xb[:, perm] = b.X
    assert _subspace_distance(a.X, Xb) < 1e-9
    lb = np.empty_like(b.depths)
    lb[:, perm] = b.depths
    np.testing.assert_allclose(a.depths, lb, atol=1e-8)


def test_not_converged_flag():
    u, _, _ = _scene()
    r = subsfm.projective(u, max_iterations=3)
    assert not r.converged and r.iterations == 3 and len(r.history) == 3


def test_bad_inputs_raise():
    u, _, _ = _scene(m=6, n=12)
    with pytest.raises(ValueError, match=r"u must have shape \(m, n, 2\)"):
        subsfm.projective(np.zeros((6, 12, 3)))
    with pytest.raises(subsfm.Error) as e:
        subsfm.projective(u[:1])
    assert e.value.status == subsfm.lib.SUBSFM_ERR_BAD_SIZE
    bad = u.copy()
    bad[2, 3, 0] = np.nan
    with pytest.raises(subsfm.Error) as e:
        subsfm.projective(bad)
    assert e.value.status == subsfm.lib.SUBSFM_ERR_NONFINITE
    dup = u.copy()
    dup[:, 5] = dup[:, 2]
    with pytest.raises(subsfm.Error) as e:
        subsfm.projective(dup)
    assert e.value.status == subsfm.lib.SUBSFM_ERR_DUPLICATE_POINTS
    same = np.repeat(u[:1], 6, axis=0)
    with pytest.raises(subsfm.Error) as e:
        subsfm.projective(same)
    assert e.value.status == subsfm.lib.SUBSFM_ERR_NO_MOTION
    with pytest.raises(subsfm.Error) as e:
        subsfm.projective(u, tolerance=0.0)
    assert e.value.status == subsfm.lib.SUBSFM_ERR_BAD_OPTION
    with pytest.raises(subsfm.Error) as e:
        subsfm.projective(u, max_iterations=0)
    assert e.value.status == subsfm.lib.SUBSFM_ERR_BAD_OPTION
    with pytest.raises(ValueError):
        subsfm.projective(u, depths="nonsense")
    with pytest.raises(subsfm.Error) as e:
        subsfm.projective(np.zeros((4, 1001, 2)) + np.arange(1001)[None, :, None], dual=True)
    assert e.value.status == subsfm.lib.SUBSFM_ERR_BAD_SIZE


def test_degenerate_affine_images():
    u, _, _ = _scene(m=6, n=12)
    v = np.stack([u[0] @ np.array([[1 + 0.1 * i, 0.0], [-0.05 * i, 1.0]]).T + 3 * i for i in range(6)])
    with pytest.raises(subsfm.Error) as e:
        subsfm.projective(v)
    assert e.value.status == subsfm.lib.SUBSFM_ERR_DEGENERATE


def test_eval_helpers_bad_input():
    _, _, X = _scene()
    with pytest.raises(ValueError):
        subsfm.euclidean_fit(np.zeros((3, 15)), X)
    with pytest.raises(subsfm.Error) as e:
        subsfm.projective_invariant(X[:, :5])
    assert e.value.status == subsfm.lib.SUBSFM_ERR_BAD_SIZE
    with pytest.raises(subsfm.Error):
        subsfm.scene_projective(n=15, m=10, distance=10.0)
    with pytest.raises(TypeError):
        subsfm.scene_projective(bogus=1.0)


def test_stream_matches_batch_and_properties():
    u, _, _ = _scene(m=20, noise=1.0, seed=13)
    s = subsfm.ProjectiveStream(15, window=10, capacity=20)
    assert s.frames == 0
    s.add_frame(u[0])
    with pytest.raises(subsfm.Error) as e:
        s.sigma_hat
    assert e.value.status == subsfm.lib.SUBSFM_ERR_STREAM_TOO_SHORT
    for i in range(1, 20):
        s.add_frame(u[i])
    b = subsfm.projective(u)
    assert s.frames == 20
    assert s.P.shape == (20, 3, 4) and s.X.shape == (4, 15) and s.depths.shape == (20, 15)
    assert abs(s.sigma_hat / b.sigma_hat - 1) < 0.05
    assert s.proximity > 0 and 0 < s.proximity_ratio < 1
    assert s.history.shape == (19,) and s.history[-1] == s.proximity
    assert s.sigma_hat_history[-1] == s.sigma_hat and not s.converged
    with pytest.raises(subsfm.Error) as e:
        s.add_frame(u[0])
    assert e.value.status == subsfm.lib.SUBSFM_ERR_STREAM_FULL


def test_stream_bad_frames_leave_state_valid():
    u, _, _ = _scene(m=6, n=12, noise=0.5, seed=17)
    s = subsfm.ProjectiveStream(12, capacity=6)
    for i in range(3):
        s.add_frame(u[i])
    before = (s.P.copy(), s.X.copy(), s.sigma_hat)
    with pytest.raises(ValueError, match=r"\(n_points=12, 2\)"):
        s.add_frame(u[3, :11])
    bad = u[3].copy()
    bad[0, 0] = np.inf
    with pytest.raises(subsfm.Error) as e:
        s.add_frame(bad)
    assert e.value.status == subsfm.lib.SUBSFM_ERR_NONFINITE
    line = np.stack([np.arange(12.0), 2 * np.arange(12.0) + 1], axis=1)
    with pytest.raises(subsfm.Error) as e:
        s.add_frame(line)
    assert e.value.status == subsfm.lib.SUBSFM_ERR_DEGENERATE
    assert s.frames == 3
    np.testing.assert_array_equal(s.P, before[0])
    np.testing.assert_array_equal(s.X, before[1])
    s.add_frame(u[3])
    assert s.frames == 4
    with pytest.raises(subsfm.Error) as e:
        subsfm.ProjectiveStream(12, window=0)
    assert e.value.status == subsfm.lib.SUBSFM_ERR_BAD_OPTION
    with pytest.raises(subsfm.Error) as e:
        subsfm.ProjectiveStream(5)
    assert e.value.status == subsfm.lib.SUBSFM_ERR_BAD_SIZE


def test_acceleration_keyword_same_answer_fewer_iterations():
    for slow in (False, True):
        u, _, _ = _scene(slow=slow)
        a = subsfm.projective(u)
        p = subsfm.projective(u, acceleration=0)
        assert a.converged and p.converged
        assert a.iterations < p.iterations
        np.testing.assert_allclose(a.depths, p.depths, atol=1e-7)
        assert a.sigma_hat < 1e-8 and p.sigma_hat < 1e-8
    with pytest.raises(subsfm.Error) as e:
        subsfm.projective(u, acceleration=-1)
    assert e.value.status == subsfm.lib.SUBSFM_ERR_BAD_OPTION


def test_stream_sizes_beyond_a_c_int_raise_value_error():
    for kwargs in ({"n_points": 10**12}, {"n_points": 15, "capacity": 2**40}):
        with pytest.raises(ValueError, match="does not fit a C int"):
            subsfm.ProjectiveStream(**kwargs)


def test_visible_mask_incomplete_tracks():
    u, _, _ = subsfm.scene_projective(n=30, m=8, noise_px=0.0, seed=4)
    rng = np.random.default_rng(3)
    vis = rng.random(u.shape[:2]) > 0.3
    vis[0, ::2] = vis[1, 1::2] = vis[2, :] = True
    u = u.copy()
    u[~vis] = np.nan
    r = subsfm.projective(u, visible=vis, max_iterations=2000)
    assert r.converged and r.sigma_hat < 1e-7
    assert np.all(r.depths[~vis] == 0.0)
    # a 0/1 integer mask is the same mask (as refine() and small_baseline() take it)
    r2 = subsfm.projective(u, visible=vis.astype(int), max_iterations=2000)
    np.testing.assert_array_equal(r2.P, r.P)
    with pytest.raises(ValueError, match="dtype"):
        subsfm.projective(u, visible=vis.astype(float))
    with pytest.raises(ValueError, match="shape"):
        subsfm.projective(u, visible=vis[:, :5])
    few = vis.copy()
    few[3, 5:] = False
    with pytest.raises(subsfm.Error) as e:
        subsfm.projective(u, visible=few)
    assert e.value.status == subsfm.lib.SUBSFM_ERR_DEGENERATE


def test_robust_mode_reports_inliers():
    u, _, _ = subsfm.scene_projective(n=40, m=8, noise_px=1.0, seed=12)
    moved = u.copy()
    bad = np.arange(40) % 5 == 1
    moved[:, bad] += 20.0 * np.stack([np.cos(np.arange(8))[:, None] * np.ones(bad.sum()),
                                      np.sin(np.arange(8))[:, None] * np.ones(bad.sum())], -1)
    r = subsfm.projective(moved, robust=True, robust_seed=3)
    assert r.inliers.dtype == bool and r.inliers.shape == (40,)
    assert np.array_equal(r.inliers, ~bad) and r.inlier_count == 32
    clean = subsfm.projective(u[:, ~bad])
    assert abs(r.sigma_hat / clean.sigma_hat - 1.0) < 1e-9
    assert subsfm.projective(u).inliers is None
    with pytest.raises(subsfm.Error):
        subsfm.projective(moved, robust=True, robust_threshold=0.1)
