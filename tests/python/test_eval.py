"""subsfm.eval through the public Python API: error measures, outlier rule,
the small-baseline scene generator and their bad-input exceptions."""
import math

import numpy as np
import pytest

import subsfm


def rot_z(deg):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_rotation_error_single_and_stacked():
    assert subsfm.rotation_error(np.eye(3), rot_z(30.0)) == pytest.approx(30.0, abs=1e-12)
    assert subsfm.rotation_error(np.eye(3), rot_z(1e-9)) == pytest.approx(1e-9, rel=1e-9)
    Rt = np.stack([np.eye(3)] * 4)
    Re = np.stack([rot_z(d) for d in (0.0, 1.0, 2.0, 3.0)])
    per_frame = subsfm.rotation_error(Rt, Re)
    assert per_frame.shape == (4,)
    np.testing.assert_allclose(per_frame, [0.0, 1.0, 2.0, 3.0], atol=1e-12)
    assert subsfm.rotation_error_mean(Rt, Re) == pytest.approx(2.0, abs=1e-12)


def test_vector_measures():
    T = np.array([[0.0, 0, 0], [1, 2, 3], [-2, 0.5, 1]])
    assert subsfm.translation_error(T, 5.0 * T) == pytest.approx(0.0, abs=1e-12)
    assert subsfm.translation_error(T, -T) == 180.0
    Z = np.array([100.0, 250.0, 390.0])
    assert subsfm.depth_error(Z, -Z) == 180.0
    assert subsfm.vector_angle_error([1.0, 0.0], [0.0, 2.0]) == pytest.approx(90.0)
    n = np.array([0.0, 0.0, 1.0])
    m = np.array([math.sin(math.radians(20.0)), 0.0, math.cos(math.radians(20.0))])
    assert subsfm.normal_error(n, m) == pytest.approx(20.0, abs=1e-12)
    assert subsfm.normal_error(n, -m) == pytest.approx(20.0, abs=1e-12)


def test_outliers():
    t = np.arange(200.0)
    errors = np.stack([1.0 + 0.5 * np.sin(1.0 + 7.0 * t + 3.0 * k) for k in range(3)], axis=1)
    errors[17, 2] = 1000.0
    errors[50, 0] = np.nan
    mask, count = subsfm.outliers(errors)
    assert count == 2 and mask.dtype == bool
    assert list(np.flatnonzero(mask)) == [17, 50]
    mask, count = subsfm.outliers(errors, k_sigma=20.0)
    assert count == 1 and mask[50]


@pytest.mark.parametrize("motion,rank", [("general", 3), ("planar", 2), ("linear", 1)])
def test_scene_small_baseline(motion, rank):
    s = subsfm.scene_small_baseline(motion=motion, tau=(0.3, 0.4), seed=3)
    assert s.x.shape == (8, 20, 2) and s.R.shape == (8, 3, 3)
    assert s.T.shape == (8, 3) and s.Z.shape == (20,)
    assert 0.3 <= s.tau <= 0.4
    assert np.linalg.norm(s.T, axis=1).max() / s.Z.min() == pytest.approx(s.tau, rel=1e-14)
    np.testing.assert_array_equal(s.R[0], np.eye(3))
    assert np.all(np.abs(s.x[0]) <= 1.0) and np.all((s.Z >= 100) & (s.Z <= 400))
    sv = np.linalg.svd(s.T[1:].T, compute_uv=False)
    assert sv[rank - 1] > 1e-3 * sv[0]
    if rank < 3:
        assert sv[rank] < 1e-14 * sv[0]
        assert s.normal.shape == (3,)
        assert np.abs(s.T[1:] @ s.normal).max() < 1e-14 * np.abs(s.T).max()
    else:
        assert s.normal is None
    # equation (1) reproduces the images
    xh = np.concatenate([s.x[0], np.ones((20, 1))], axis=1)
    for i in range(8):
        q = (xh - s.T[i] / s.Z[:, None]) @ s.R[i].T
        np.testing.assert_allclose(q[:, :2] / q[:, 2:], s.x[i], atol=1e-14)
    # determinism, and the noise leaves the geometry alone
    again = subsfm.scene_small_baseline(motion=motion, tau=(0.3, 0.4), seed=3)
    np.testing.assert_array_equal(again.x, s.x)
    noisy = subsfm.scene_small_baseline(motion=motion, tau=(0.3, 0.4), seed=3, noise_px=1.0)
    np.testing.assert_array_equal(noisy.T, s.T)
    assert not np.array_equal(noisy.x, s.x)


def test_scene_noise_level():
    clean = subsfm.scene_small_baseline(np=1000, motion="planar", seed=11)
    noisy = subsfm.scene_small_baseline(np=1000, motion="planar", seed=11, noise_px=2.0)
    sd = np.std((noisy.x - clean.x) * 250.0, ddof=1)
    assert sd == pytest.approx(2.0, rel=0.03)


def test_bad_input():
    with pytest.raises(ValueError, match="motion"):
        subsfm.scene_small_baseline(motion="circular")
    with pytest.raises(ValueError, match="tau"):
        subsfm.scene_small_baseline(tau=(0.1, 0.2, 0.3))
    with pytest.raises(subsfm.Error) as info:
        subsfm.scene_small_baseline(np=0)
    assert info.value.status == subsfm.lib.SUBSFM_ERR_BAD_SIZE
    with pytest.raises(subsfm.Error) as info:
        subsfm.scene_small_baseline(tau=(0.5, 1.2))
    assert info.value.status == subsfm.lib.SUBSFM_ERR_BAD_OPTION
    with pytest.raises(subsfm.Error) as info:
        subsfm.scene_small_baseline(fov_deg=float("nan"))
    assert info.value.status == subsfm.lib.SUBSFM_ERR_BAD_OPTION
    with pytest.raises(ValueError, match=r"R_est must have shape \(3, 3\)"):
        subsfm.rotation_error(np.eye(3), np.eye(4))
    with pytest.raises(ValueError, match=r"T_est must have shape \(nf=4, 3\)"):
        subsfm.translation_error(np.zeros((4, 3)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"n_true must have shape \(3,\)"):
        subsfm.normal_error([1.0, 0.0], [1.0, 0.0])
    with pytest.raises(ValueError, match=r"errors must have shape \(ntrials, nparams\), got \(5,\)"):
        subsfm.outliers(np.zeros(5))
    with pytest.raises(subsfm.Error) as info:
        subsfm.depth_error(np.zeros(3), np.ones(3))
    assert info.value.status == subsfm.lib.SUBSFM_ERR_DEGENERATE
    with pytest.raises(subsfm.Error) as info:
        subsfm.rotation_error_mean(np.eye(3)[None], np.eye(3)[None])
    assert info.value.status == subsfm.lib.SUBSFM_ERR_BAD_SIZE
    with pytest.raises(subsfm.Error) as info:
        subsfm.rotation_error(np.full((3, 3), np.inf), np.eye(3))
    assert info.value.status == subsfm.lib.SUBSFM_ERR_NONFINITE
    with pytest.raises(subsfm.Error) as info:
        subsfm.outliers(np.zeros((4, 2)), k_sigma=-1.0)
    assert info.value.status == subsfm.lib.SUBSFM_ERR_BAD_OPTION


def test_scene_arguments_out_of_c_range():
    with pytest.raises(ValueError, match="seed"):
        subsfm.scene_small_baseline(seed=-1)
    with pytest.raises(ValueError, match="np"):
        subsfm.scene_small_baseline(np=2**40)
    # a single tau and depth are accepted as degenerate ranges
    s = subsfm.scene_small_baseline(tau=0.25, depth=200.0, seed=1)
    assert s.tau == 0.25 and np.all(s.Z == 200.0)
