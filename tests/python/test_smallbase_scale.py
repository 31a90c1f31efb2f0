"""subsfm.small_baseline on large windows through the public Python API: the general and
linear paths are linear in np (no np x np matrix); the planar methods keep their dense
limit (np + 3 nf <= 46340) with a SIZE_OVERFLOW error; method "auto" solves planar motion
above SUBSFM_SB_AUTO_PLANAR_MAX_POINTS with "linear_motion"."""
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


def test_auto_planar_above_the_limit_uses_linear_motion():
    n = L.SUBSFM_SB_AUTO_PLANAR_MAX_POINTS + 1
    s = subsfm.scene_small_baseline(np=n, motion="planar", tau=(0.2, 0.3), seed=99)
    r = subsfm.small_baseline(s.x)
    assert r.status == 0 and r.motion == "planar" and r.method == "linear_motion"
    assert max(errors(s, r)) < 1e-6


def test_planar_methods_keep_their_size_limit():
    x = np.zeros((8, 46341 - 24, 2))
    with pytest.raises(subsfm.Error) as info:
        subsfm.small_baseline(x, method="hybrid")
    assert info.value.status == L.SUBSFM_ERR_SIZE_OVERFLOW
