"""subsfm.small_baseline on large windows through the public Python API: every method is
linear in np (no np x np matrix), and method "auto" solves planar motion with "hybrid" at
any size (before issue 12 the dense planar methods stopped at 1000 points for "auto")."""
import numpy as np
import pytest

import subsfm
from subsfm import _lib

L = _lib.lib


def errors(scene, res):
    return (subsfm.rotation_error_mean(scene.R, res.R), subsfm.translation_error(scene.T, res.T),
            subsfm.depth_error(scene.Z, res.Z))


@pytest.mark.parametrize("motion", ["general", "linear"])
def test_large_window_noise_free(motion):
    s = subsfm.scene_small_baseline(np=3000, motion=motion, tau=(0.15, 0.25), seed=8)
    x = s.x.copy()
    r = subsfm.small_baseline(s.x, motion="auto")
    assert r.status == 0 and r.converged and r.motion == motion
    assert max(errors(s, r)) < 1e-8
    assert np.array_equal(x, s.x)


def test_auto_planar_with_many_points_uses_hybrid():
    s = subsfm.scene_small_baseline(np=3001, motion="planar", tau=(0.2, 0.3), seed=99)
    r = subsfm.small_baseline(s.x)
    assert r.status == 0 and r.motion == "planar" and r.method == "hybrid"
    assert max(errors(s, r)) < 1e-6


def test_planar_methods_have_no_dense_size_limit():
    s = subsfm.scene_small_baseline(np=46341 - 24, motion="planar", tau=(0.2, 0.3), seed=5)
    r = subsfm.small_baseline(s.x, method="hybrid")
    assert r.status == 0 and r.method == "hybrid"
    assert max(errors(s, r)) < 1e-6
