"""Linear motion through the public Python API: a track at the focus of expansion is a
far point (SmallBaselineResult.far_points), not a failed window; a track that contradicts
every positive depth still raises POINT_AT_INFINITY."""
import numpy as np
import pytest

import subsfm
from subsfm import _lib

L = _lib.lib


def project(R, T, X):
    """x (nf, 2) of the world point X under (1): R^i (X - T^i), divided by its z."""
    w = np.einsum("iab,ib->ia", R, X[None, :] - T)
    return w[:, :2] / w[:, 2:3]


def foe_scene(seed, noise_px):
    """The linear Table 1 scene of `seed` with point 0 moved onto the focus of expansion,
    plus the noise of its noisy twin (same seed, same geometry)."""
    clean = subsfm.scene_small_baseline(motion="linear", tau=(0.1, 0.2), seed=seed)
    noisy = subsfm.scene_small_baseline(motion="linear", tau=(0.1, 0.2), noise_px=noise_px, seed=seed)
    t = clean.T[-1]
    x = clean.x.copy()
    x[:, 0] = project(clean.R, clean.T, clean.Z[0] * np.r_[t[:2] / t[2], 1.0])
    return clean, x + (noisy.x - clean.x)


@pytest.mark.parametrize("seed", [4, 11, 35, 45])
def test_point_at_the_focus_of_expansion_is_far(seed):
    scene, x = foe_scene(seed, 1.5)
    r = subsfm.small_baseline(x, motion="linear")
    assert r.status == 0 and r.far_points in (1, 2)  # seed 11 has a second point near the focus
    assert np.all(np.isfinite(r.R)) and np.all(np.isfinite(r.T)) and np.all(r.Z > 0)
    assert r.Z[0] == r.Z.max() and r.Z[0] > 100 and np.sum(r.Z == r.Z[0]) == r.far_points
    assert abs(r.Z[r.Z < r.Z[0]].mean() - 1.0) < 1e-12  # far points are out of the scale rule
    # the motion is as good as without the track at all (19 points)
    r19 = subsfm.small_baseline(x[:, 1:], motion="linear")
    assert subsfm.rotation_error_mean(scene.R, r.R) < subsfm.rotation_error_mean(scene.R, r19.R) + 0.1
    assert subsfm.translation_error(scene.T, r.T) < 8.0
    assert r.residual < 3.0 * r.noise_level


def test_no_far_points_without_noise_and_on_ordinary_scenes():
    scene, x = foe_scene(4, 0.0)
    r = subsfm.small_baseline(x, motion="linear")
    assert r.status == 0 and r.far_points == 0
    assert subsfm.translation_error(scene.T, r.T) < 1e-6
    for seed in range(3):
        s = subsfm.scene_small_baseline(motion="linear", tau=(0.1, 0.2), noise_px=1.0, seed=seed)
        assert subsfm.small_baseline(s.x).far_points == 0


def test_track_against_every_positive_depth_raises():
    s = subsfm.scene_small_baseline(motion="linear", tau=(0.2, 0.3), seed=4)
    p = int(np.argmax(np.linalg.norm(s.x[-1] - s.x[0], axis=1)))
    x = s.x.copy()
    x[:, p] = project(s.R, s.T, -s.Z[p] * np.r_[s.x[0, p], 1.0])  # behind camera 0
    with pytest.raises(subsfm.Error) as e:
        subsfm.small_baseline(x, motion="linear")
    assert e.value.status == L.SUBSFM_ERR_POINT_AT_INFINITY


def test_linear_motion_baseline_on_a_noisy_second_singular_vector():
    # Table 2's scene of trial 10 (tau 0.1-0.2, 2 px): the paper's baseline under the planar
    # assumption used to fail (magnitudes s_j / c_j of a noise-dominated second direction)
    s = subsfm.scene_small_baseline(motion="planar", tau=(0.1, 0.2), noise_px=2.0, seed=100010)
    r = subsfm.small_baseline(s.x, motion="planar", method="linear_motion", refit_steps=0)
    assert r.status in (0, 2) and np.all(np.isfinite(r.T)) and np.all(r.Z > 0)
    clean = subsfm.scene_small_baseline(motion="planar", tau=(0.1, 0.2), seed=100010)
    r = subsfm.small_baseline(clean.x, motion="planar", method="linear_motion", refit_steps=0)
    assert subsfm.translation_error(clean.T, r.T) < 1e-6 and subsfm.depth_error(clean.Z, r.Z) < 1e-6
