"""The entry points over whole sets of incomplete tracks (issue 13):
subsfm.triangulate_projective (optimal triangulation, cameras fixed) and
subsfm.reconstruct_projective (the library's chain for incomplete tracks)."""
import numpy as np
import pytest

import subsfm


def _incomplete(n=60, m=8, noise_px=0.0, seed=3, missing=0.35):
    u, P, X = subsfm.scene_projective(n=n, m=m, noise_px=noise_px, seed=seed)
    rng = np.random.default_rng(seed)
    vis = rng.random((m, n)) >= missing
    for j in np.nonzero(vis.sum(0) < 2)[0]:
        vis[:2, j] = True
    u = u.copy()
    u[~vis] = np.nan                     # never read
    return u, P, X, vis


def _rms(P, X, u, vis):
    x = np.einsum("mij,jn->mni", P, X)
    e = np.sum((x[..., :2] / x[..., 2:3] - np.nan_to_num(u)) ** 2, -1)
    return float(np.sqrt(e[vis].mean()))


def test_triangulate_noise_free_recovers_every_track():
    u, P, X, vis = _incomplete()
    Xh, cost = subsfm.triangulate_projective(u, P, visible=vis)
    assert Xh.shape == (4, 60) and cost.shape == (60,)
    assert cost.max() < 1e-16
    cosines = np.abs(np.sum(Xh * X, 0)) / np.linalg.norm(X, axis=0)
    assert cosines.min() > 1 - 1e-12


def test_triangulate_never_worse_than_its_start():
    u, P, X, vis = _incomplete(noise_px=2.0)
    X0 = X + np.random.default_rng(1).normal(0.0, 30.0, X.shape)
    Xh, cost = subsfm.triangulate_projective(u, P, visible=vis, X_start=X0)
    x = np.einsum("mij,jn->mni", P, X0)
    c0 = np.where(vis, np.sum((x[..., :2] / x[..., 2:3] - np.nan_to_num(u)) ** 2, -1), 0.0).sum(0)
    assert np.all(cost <= c0 * (1 + 1e-12))


def test_reconstruct_noise_free_and_noisy():
    u, P, X, vis = _incomplete()
    r = subsfm.reconstruct_projective(u, vis)
    assert r.converged and _rms(r.P, r.X, u, vis) < 1e-9
    u, P, X, vis = _incomplete(noise_px=1.0, seed=5)
    r = subsfm.reconstruct_projective(u, vis)
    Xt, _ = subsfm.triangulate_projective(u, P, visible=vis)
    ref = subsfm.refine_projective(np.nan_to_num(u), P, Xt, visible=vis, max_iterations=500)
    assert r.cost <= ref.cost * (1 + 1e-6)
    assert r.cost <= r.initial_cost


def test_bad_inputs_raise():
    u, P, X, vis = _incomplete()
    with pytest.raises(ValueError):
        subsfm.triangulate_projective(u[:, :, :1], P, visible=vis)
    with pytest.raises(ValueError):
        subsfm.reconstruct_projective(u, vis[:, :5])
    bad = vis.copy()
    bad[3, 5:] = False                   # image 3 sees at most 5 tracks
    u2 = np.where(bad[..., None], np.nan_to_num(u, nan=100.0), np.nan)
    for j in np.nonzero(bad.sum(0) < 2)[0]:
        bad[4:6, j] = True
        u2[4:6, j] = 100.0 + j
    with pytest.raises(subsfm.Error) as e:
        subsfm.reconstruct_projective(u2, bad)
    assert e.value.status == subsfm.lib.SUBSFM_ERR_DEGENERATE
