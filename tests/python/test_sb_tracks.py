"""small_baseline(robust=, visible=) and result.inliers (subsfm_sb_solve_visible, issue 13)."""
import numpy
import pytest

import subsfm

F = 250.0


def _scene(seed=21, noise=0.0):
    return subsfm.scene_small_baseline(noise_px=noise, seed=seed)


def test_plain_solve_keeps_every_track():
    r = subsfm.small_baseline(_scene().x)
    assert r.inliers.dtype == bool and r.inliers.all() and r.hypotheses == 0
    assert not r.stages & subsfm.lib.SUBSFM_SB_STAGE_OUTLIERS
    off = subsfm.small_baseline(_scene(noise=1.0).x, robust=False)
    auto = subsfm.small_baseline(_scene(noise=1.0).x)  # clean: the test does not fire, same bits
    assert numpy.array_equal(off.R, auto.R) and numpy.array_equal(off.T, auto.T)
    assert numpy.array_equal(off.Z, auto.Z)
    with pytest.raises(ValueError):
        subsfm.small_baseline(_scene().x, robust="sometimes")


def test_robust_marks_the_jumping_tracks():
    s = _scene(noise=1.0)
    x = s.x.copy()
    bad = [3, 11, 17]
    for k, p in enumerate(bad):
        x[2 + k:, p, 0] += (10.0 + 10 * k) / F
    r = subsfm.small_baseline(x, robust=True, seed=4)
    assert not r.inliers[bad].any()
    assert r.inliers.sum() >= 16 and r.hypotheses >= 3
    clean = subsfm.small_baseline(s.x)  # the same scene without the jumps
    assert subsfm.translation_error(s.T, r.T) < 1.5 * subsfm.translation_error(s.T, clean.T)
    # the plain solve cannot explain the jumps: with the noise level given, its best
    # answer (the wide-baseline start's, issue 11) is qualified, never OK
    plain = subsfm.small_baseline(x, noise_sigma=1.0 / F, robust=False)
    assert plain.misfit and plain.status == 2 and plain.data_noise_level == 1.0 / F
    d = subsfm.small_baseline(x, seed=4)  # the default call: its test fires, the robust stage runs
    assert d.stages & subsfm.lib.SUBSFM_SB_STAGE_OUTLIERS and not d.inliers[bad].any()
    again = subsfm.small_baseline(x, robust=True, seed=4)
    assert numpy.array_equal(again.T, r.T) and numpy.array_equal(again.inliers, r.inliers)


def test_visible_noise_free_recovers_the_scene():
    s = _scene(seed=22)
    x = s.x.copy()
    vis = numpy.ones((8, 20), bool)
    vis[5:, 14:] = False
    x[~vis] = numpy.nan  # never read
    r = subsfm.small_baseline(x, visible=vis)
    assert r.inliers.all()
    assert subsfm.rotation_error_mean(s.R, r.R) < 1e-7
    assert subsfm.depth_error(s.Z, r.Z) < 1e-7


def test_visible_errors_are_clear():
    s = _scene()
    with pytest.raises(ValueError, match="visible must have shape"):
        subsfm.small_baseline(s.x, visible=numpy.ones((8, 19), bool))
    vis = numpy.ones((8, 20), bool)
    vis[0, 2] = False
    with pytest.raises(subsfm.Error, match="frame 0 must observe"):
        subsfm.small_baseline(s.x, visible=vis)
    vis = numpy.ones((8, 20), bool)
    vis[7, :13] = False
    with pytest.raises(subsfm.Error, match="observed in every frame"):
        subsfm.small_baseline(s.x, visible=vis)
    with pytest.raises(subsfm.Error):
        subsfm.small_baseline(s.x, robust=True, robust_hypotheses=0)
