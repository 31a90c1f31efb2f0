"""subsfm.small_baseline through the public Python API: noise-free recovery,
motion detection, rotation-only windows, and every bad-input status."""
import numpy as np
import pytest

import subsfm
from subsfm import _lib

L = _lib.lib


def errors(scene, res):
    return (subsfm.rotation_error_mean(scene.R, res.R), subsfm.translation_error(scene.T, res.T),
            subsfm.depth_error(scene.Z, res.Z))


@pytest.mark.parametrize("motion", ["general", "linear", "planar"])
def test_noise_free_recovery(motion):
    for seed in range(5):
        s = subsfm.scene_small_baseline(motion=motion, tau=(0.1, 0.6), seed=seed)
        r = subsfm.small_baseline(s.x, motion=motion)
        assert r.status == 0 and r.converged
        assert max(errors(s, r)) < 1e-6
        assert r.R.shape == (8, 3, 3) and r.T.shape == (8, 3) and r.Z.shape == (20,)
        assert abs(r.Z.mean() - 1.0) < 1e-12
        assert r.singular_values.shape == (3,)
        assert r.motion == motion
        if motion == "planar":
            assert r.normal is None or r.normal.shape == (3,)
        else:
            assert r.normal is None


def test_auto_detects_noise_free_types_and_input_is_untouched():
    for motion in ["general", "planar", "linear"]:
        s = subsfm.scene_small_baseline(motion=motion, tau=(0.2, 0.3), seed=11)
        x = s.x.copy()
        r = subsfm.small_baseline(s.x)
        assert r.motion == motion
        assert np.array_equal(x, s.x)


def test_correction_off_and_baseline_method():
    s = subsfm.scene_small_baseline(tau=(0.3, 0.4), seed=4)
    off = subsfm.small_baseline(s.x, motion="general", correct_approximation=False)
    assert errors(s, off)[1] > 1e-3
    lm = subsfm.small_baseline(s.x, motion="general", method="linear_motion")
    assert lm.method == "linear_motion" and max(errors(s, lm)) < 1e-6
    ri = subsfm.small_baseline(s.x, initial_rotations=s.R)
    assert max(errors(s, ri)) < 1e-6


def test_noisy_solve_is_reasonable():
    s = subsfm.scene_small_baseline(tau=(0.2, 0.3), noise_px=1.0, seed=2)
    r = subsfm.small_baseline(s.x, motion="general", noise_sigma=1.0 / 250.0)
    e = errors(s, r)
    assert r.status == 0 and e[0] < 2.0 and e[1] < 30.0
    assert 0.0 < r.residual < 0.02


def pure_rotation_x(s):
    x0 = np.column_stack([s.x[0], np.ones(len(s.Z))])
    x = np.empty_like(s.x)
    for i in range(len(s.R)):
        w = x0 @ s.R[i].T
        x[i] = w[:, :2] / w[:, 2:]
    return x


def test_rotation_only():
    s = subsfm.scene_small_baseline(seed=5)
    r = subsfm.small_baseline(pure_rotation_x(s))
    assert r.motion == "rotation" and r.status == L.SUBSFM_ROTATION_ONLY
    assert subsfm.rotation_error_mean(s.R, r.R) < 1e-9
    assert np.all(r.T == 0.0) and np.all(r.Z == 1.0)
    tiny = subsfm.scene_small_baseline(tau=0.0005, noise_px=1.0, seed=6)
    r = subsfm.small_baseline(tiny.x, noise_sigma=1.0 / 250.0)
    assert r.motion == "rotation"


def test_not_converged_is_reported():
    s = subsfm.scene_small_baseline(tau=(0.2, 0.3), seed=1)
    r = subsfm.small_baseline(s.x, max_iterations=2, select=False)   # the paper's path
    assert r.status == L.SUBSFM_NOT_CONVERGED and not r.converged and r.iterations == 2


def status_of(fn):
    with pytest.raises(subsfm.Error) as info:
        fn()
    return info.value.status


def test_bad_input_statuses():
    s = subsfm.scene_small_baseline(seed=3)
    x = s.x
    assert status_of(lambda: subsfm.small_baseline(x[:1])) == L.SUBSFM_ERR_BAD_SIZE
    with pytest.warns(subsfm.InputWarning, match="8 frames of 7 points"):
        assert status_of(lambda: subsfm.small_baseline(x[:, :7])) == L.SUBSFM_ERR_BAD_SIZE
    assert status_of(lambda: subsfm.small_baseline(x[:3], motion="general")) == L.SUBSFM_ERR_BAD_SIZE
    bad = x.copy()
    bad[2, 3, 0] = np.nan
    assert status_of(lambda: subsfm.small_baseline(bad)) == L.SUBSFM_ERR_NONFINITE
    bad[2, 3, 0] = np.inf
    assert status_of(lambda: subsfm.small_baseline(bad)) == L.SUBSFM_ERR_NONFINITE
    bad = x.copy()
    bad[4, 1, 1] = 1e8
    assert status_of(lambda: subsfm.small_baseline(bad)) == L.SUBSFM_ERR_POINT_AT_INFINITY
    bad = x.copy()
    bad[:, 5] = bad[:, 9]
    assert status_of(lambda: subsfm.small_baseline(bad)) == L.SUBSFM_ERR_DUPLICATE_POINTS
    same = np.repeat(x[:1], 8, axis=0)
    assert status_of(lambda: subsfm.small_baseline(same)) == L.SUBSFM_ERR_NO_MOTION
    R = s.R.copy()
    R[3] *= 2.0
    assert status_of(lambda: subsfm.small_baseline(x, initial_rotations=R)) == L.SUBSFM_ERR_BAD_OPTION
    R[3] = np.nan
    assert status_of(lambda: subsfm.small_baseline(x, initial_rotations=R)) == L.SUBSFM_ERR_NONFINITE
    for kwargs in [dict(max_iterations=0), dict(tolerance=0.0), dict(tolerance=np.nan),
                   dict(noise_sigma=-1.0), dict(refit_steps=-1), dict(multiple_b_count=0),
                   dict(multiple_b_alpha_deg=95.0), dict(known_normal=[0, 0, 0]),
                   dict(motion="linear", method="general"), dict(motion="planar", method="linear")]:
        assert status_of(lambda: subsfm.small_baseline(x, **kwargs)) == L.SUBSFM_ERR_BAD_OPTION, kwargs


def test_bad_python_arguments():
    s = subsfm.scene_small_baseline(seed=3)
    with pytest.raises(ValueError, match="motion"):
        subsfm.small_baseline(s.x, motion="spiral")
    with pytest.raises(ValueError, match="method"):
        subsfm.small_baseline(s.x, method="magic")
    with pytest.raises(ValueError, match=r"x must have shape \(nf, np, 2\), got \(8, 20, 3\)"):
        subsfm.small_baseline(np.zeros((8, 20, 3)))
    with pytest.raises(ValueError, match="initial_rotations"):
        subsfm.small_baseline(s.x, initial_rotations=np.zeros((7, 3, 3)))
    with pytest.raises(ValueError, match="max_iterations"):
        subsfm.small_baseline(s.x, max_iterations=2 ** 40)
