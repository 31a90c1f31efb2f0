"""The messages a user sees for the common slips (issue 14) and the argument
corners of the shim (issue 15), each checked on its text."""
import copy

import numpy as np
import pytest

import subsfm

L = subsfm.lib


def _scene(seed=3, motion="general"):
    return subsfm.scene_small_baseline(seed=seed, motion=motion, noise_px=0.5)


# ---- shapes name their axes ------------------------------------------------------------

def test_shape_messages_name_the_axes():
    s = _scene()
    with pytest.raises(ValueError, match=r"^x must have shape \(nf, np, 2\), got \(8, 20, 3\)$"):
        subsfm.small_baseline(np.zeros((8, 20, 3)))
    with pytest.raises(ValueError, match=r"^initial_rotations must have shape \(nf=8, 3, 3\), got \(7, 3, 3\)$"):
        subsfm.small_baseline(s.x, initial_rotations=s.R[:7])
    with pytest.raises(ValueError, match=r"^Z must have shape \(np=20,\), got \(5,\)$"):
        subsfm.refine(s.x, s.R, s.T, Z=s.Z[:5])
    with pytest.raises(ValueError, match=r"^u must have shape \(m, n, 2\), got \(3, 10\)$"):
        subsfm.projective(np.zeros((3, 10)))


def test_likely_transposition_warns_and_hints():
    s = _scene()
    xt = s.x.transpose(1, 0, 2)   # (np, nf, 2) = (20, 8, 2): 20 "frames" of 8 points
    with pytest.warns(subsfm.InputWarning,
                      match=r"x has shape \(20, 8, 2\): 20 frames of 8 points; if its axes are "
                            r"\(np, nf, 2\), pass x.transpose\(1, 0, 2\)"):
        try:
            subsfm.small_baseline(xt)
        except subsfm.Error:
            pass
    # an error status on such an array carries the same hint
    with pytest.warns(subsfm.InputWarning):
        with pytest.raises(subsfm.Error, match=r"x has nf = 9, np = 7 .*np >= 8.*pass "
                                               r"x.transpose\(1, 0, 2\)"):
            subsfm.small_baseline(np.random.default_rng(0).normal(0, 0.3, (9, 7, 2)))
    u, _, _ = subsfm.scene_projective(n=5, m=10)
    with pytest.raises(subsfm.Error, match=r"u has m = 10, n = 5 \(the solver needs m >= 2 images, "
                                           r"n >= 6 points.*pass u.transpose\(1, 0, 2\)"):
        subsfm.projective(u)


def test_pixel_input_gets_a_hint():
    s = _scene()
    pixels = 500.0 * s.x + 250.0
    with pytest.raises(ValueError, match=r"small_baseline: x looks like pixel coordinates \(median "
                                         r"\|x\| [0-9.]+; .*normalised coordinates K\^-1 \(u, v, 1\); "
                                         r"convert with subsfm.io.normalize\(u, K\)"):
        subsfm.small_baseline(pixels)
    with pytest.raises(ValueError, match=r"refine: x looks like pixel coordinates"):
        subsfm.refine(pixels, s.R, s.T, Z=s.Z)
    # one wild coordinate is not "pixels": the library refuses it with its own status
    bad = s.x.copy()
    bad[4, 1, 1] = 1e8
    with pytest.raises(subsfm.Error) as e:
        subsfm.small_baseline(bad)
    assert e.value.status == L.SUBSFM_ERR_POINT_AT_INFINITY


def test_missing_markers_point_at_the_mask():
    s = _scene()
    x = s.x.copy()
    x[3, 5] = -1.0
    x[4, 6] = -1.0
    with pytest.raises(ValueError, match=r"small_baseline: x\[3, 5\] = \(-1, -1\) and 1 entries like "
                                         r"it look like missing-data markers: small_baseline needs "
                                         r"complete tracks.*visible=mask"):
        subsfm.small_baseline(x)
    u, _, _ = subsfm.scene_projective(n=15, m=5)
    u[2, 7] = -1.0
    with pytest.raises(ValueError, match=r"projective: u\[2, 7\] = \(-1, -1\).*missing-data markers"):
        subsfm.projective(u)
    x = s.x.copy()
    x[2, 9] = np.nan
    with pytest.raises(subsfm.Error, match=r"the input contains NaN or Inf \(status -8\): x\[2, 9\] is "
                                           r"not finite \(1 entries\): the solver needs complete "
                                           r"tracks.*visible=mask"):
        subsfm.small_baseline(x)
    # with a mask the same NaN is fine where the mask says unobserved
    vis = np.ones(x.shape[:2], bool)
    vis[2, 9] = False
    r = subsfm.refine(x, s.R, s.T, Z=s.Z, visible=vis)
    assert r.converged and r.observed == x.shape[0] * x.shape[1] - 1


# ---- issue 15: the shim's argument corners ---------------------------------------------

def test_zero_d_arrays_are_not_promoted():
    with pytest.raises(ValueError, match=r"v_true must have shape \(n,\), got \(\)"):
        subsfm.vector_angle_error(1.0, 2.0)
    with pytest.raises(ValueError, match=r"Z_true must have shape \(np,\), got \(\)"):
        subsfm.depth_error(np.float64(1.0), np.array(2.0))


@pytest.mark.parametrize("value", ["no", "yes", 2, None, 1.0, np.array([True])])
def test_boolean_keywords_take_only_bools(value):
    s = _scene()
    with pytest.raises(ValueError, match=r"correct_approximation must be True or False, got "):
        subsfm.small_baseline(s.x, correct_approximation=value)
    with pytest.raises(ValueError, match=r"whiten must be True or False"):
        subsfm.small_baseline(s.x, whiten=value)
    with pytest.raises(ValueError, match=r"refine must be True or False"):
        subsfm.small_baseline(s.x, refine=value)
    u, _, _ = subsfm.scene_projective(n=15, m=5)
    with pytest.raises(ValueError, match=r"dual must be True or False"):
        subsfm.projective(u, dual=value)
    with pytest.raises(ValueError, match=r"planar must be True or False"):
        subsfm.refine(s.x, s.R, s.T, Z=s.Z, planar=value)
    with pytest.raises(ValueError, match=r"history must be True or False"):
        subsfm.refine(s.x, s.R, s.T, Z=s.Z, history=value)


def test_numpy_bools_are_bools():
    s = _scene()
    a = subsfm.small_baseline(s.x, correct_approximation=np.bool_(False))
    b = subsfm.small_baseline(s.x, correct_approximation=False)
    assert np.array_equal(a.T, b.T)


def test_numeric_keywords_refuse_text_bools_and_arrays():
    e = np.random.default_rng(1).normal(size=(50, 3))
    with pytest.raises(ValueError, match=r"k_sigma must be a number, got '8'"):
        subsfm.outliers(e, k_sigma="8")
    with pytest.raises(ValueError, match=r"k_sigma must be a number, got None"):
        subsfm.outliers(e, k_sigma=None)
    assert subsfm.outliers(e, k_sigma=np.float32(8))[1] == subsfm.outliers(e, k_sigma=8)[1]
    s = _scene()
    with pytest.raises(ValueError, match=r"max_iterations must be a number, got True"):
        subsfm.small_baseline(s.x, max_iterations=True)
    with pytest.raises(ValueError, match=r"max_iterations must be a number, got array\(\[5\]\)"):
        subsfm.small_baseline(s.x, max_iterations=np.array([5]))
    with pytest.raises(ValueError, match=r"tolerance must be a number, got '1e-9'"):
        subsfm.small_baseline(s.x, tolerance="1e-9")
    with pytest.raises(ValueError, match=r"refine_options must be a dict"):
        subsfm.small_baseline(s.x, refine_options=[1, 2])   # checked with refine=False too


def test_sizes_above_int_max_are_a_value_error():
    # zero strides: a (2^31, 8, 2) array with one double behind it; refused before any copy
    big = np.lib.stride_tricks.as_strided(np.zeros(1), shape=(2**31, 8, 2), strides=(0, 0, 0))
    with pytest.raises(ValueError, match=r"x: axis nf has 2147483648 entries; the library counts in "
                                         r"C int \(at most 2147483647\)"):
        subsfm.small_baseline(big)
    big = np.lib.stride_tricks.as_strided(np.zeros(1), shape=(2**31,), strides=(0,))
    with pytest.raises(ValueError, match=r"v_true: axis n has 2147483648 entries"):
        subsfm.vector_angle_error(big, big)


def test_stream_copies_are_independent():
    u, _, _ = subsfm.scene_projective(n=15, m=8, noise_px=0.5, seed=4)
    s = subsfm.ProjectiveStream(15, window=5, capacity=20)
    for k in range(4):
        s.add_frame(u[k])
    for c in (copy.copy(s), copy.deepcopy(s)):
        assert c.frames == 4 and np.array_equal(c.P, s.P)
        c.add_frame(u[4])
        assert c.frames == 5 and s.frames == 4
    # the copy continues exactly as the original would
    c = copy.deepcopy(s)
    for k in range(4, 8):
        s.add_frame(u[k])
        c.add_frame(u[k])
    assert np.array_equal(c.P, s.P) and c.sigma_hat == s.sigma_hat


# ---- issue 10: every figure from C -----------------------------------------------------

@pytest.mark.parametrize("motion", ["general", "planar", "linear"])
def test_residual_means_the_same_with_refine(motion):
    s = subsfm.scene_small_baseline(seed=8, motion=motion, noise_px=1.0)
    a = subsfm.small_baseline(s.x, select=False)   # the paper's path: the algebraic answer
    assert a.residual == pytest.approx(subsfm.reprojection_rms(s.x, a.R, a.T, a.Z), rel=1e-12)
    d = subsfm.small_baseline(s.x)                  # the default solve: refined already
    assert d.residual == pytest.approx(subsfm.reprojection_rms(s.x, d.R, d.T, d.Z), rel=1e-12)
    b = subsfm.small_baseline(s.x, refine=True, select=False)
    assert b.residual == pytest.approx(subsfm.reprojection_rms(s.x, b.R, b.T, b.Z), rel=1e-12)
    # the refinement lowers the re-projection error (measured on these seeds)
    assert b.residual <= a.residual * (1 + 1e-9)
    # and refine() reports it too, with the definition of the solver's report
    r = subsfm.refine(s.x, a.R, a.T, Z=a.Z)
    assert r.residual == pytest.approx(subsfm.reprojection_rms(s.x, r.R, r.T, r.Z), rel=1e-12)


def _sigma_hat_numpy(u, P, X):
    h = np.einsum("mij,jn->mni", P, X)
    r = h[..., :2] / h[..., 2:3] - u
    m, n = u.shape[:2]
    return float(np.sqrt(np.sum(r * r) / (2 * m * n - 3 * n - 11 * m + 15)))


@pytest.mark.parametrize("options", [None, {"loss": "cauchy", "loss_scale_px": 0.5}])
def test_projective_sigma_hat_keeps_its_meaning_with_refine(options):
    u, _, _ = subsfm.scene_projective(n=20, m=6, noise_px=1.0, seed=3)
    a = subsfm.projective(u)
    assert a.sigma_hat == pytest.approx(_sigma_hat_numpy(u, a.P, a.X), rel=1e-2)
    assert subsfm.projective_sigma_hat(u, a.P, a.X) == pytest.approx(_sigma_hat_numpy(u, a.P, a.X),
                                                                       rel=1e-12)
    b = subsfm.projective(u, refine=True, refine_options=options)
    # (41) of the refined cameras and points, not sqrt(robust cost / d)
    assert b.sigma_hat == pytest.approx(_sigma_hat_numpy(u, b.P, b.X), rel=1e-12)
