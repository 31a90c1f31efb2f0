"""The default solve on the real-data fixture (issue 11): the 3-frame corridor windows
that the paper's detection called linear (two translations always span a plane; the
linear answer was 3-5x the optimum's rotation error) are solved with the planar model,
and every window of 3-5 frames of the fixture stays near the provided cameras."""
import pytest

import subsfm
import subsfm.io as sio
from test_fixtures import corridor_window


def window(first, last):
    uv, K, R, t, X, _ = corridor_window(first, last)
    x = sio.normalize(uv, K)
    Rg, Tg, Zg = sio.to_window(R, t, X)
    return x, Rg, Tg


@pytest.mark.parametrize("first", [0, 1, 2])
def test_three_frames_are_planar_not_linear(first):
    x, Rg, Tg = window(first, first + 2)
    paper = subsfm.small_baseline(x, select=False)
    assert paper.motion == "linear"      # what the paper's path said (0.023-0.064 deg)
    # the pipeline's candidates without the outlier stage (robust="auto" fires on these
    # real windows: bench/bench_sb_tracks.py --real, docs/smallbase.md issue 13)
    r = subsfm.small_baseline(x, robust=False)
    assert r.status == 0 and r.motion == "planar"
    assert r.runner_up is not None and r.criterion_margin > 0
    assert r.stages & subsfm.lib.SUBSFM_SB_STAGE_REFINE
    # measured 0.011-0.013 deg, the optimum's level, against the paper path's 0.023-0.064
    assert subsfm.rotation_error_mean(Rg, r.R) < 0.6 * subsfm.rotation_error_mean(Rg, paper.R)
    assert subsfm.rotation_error_mean(Rg, r.R) < 0.02


@pytest.mark.parametrize("first,last", [(0, 3), (1, 4), (0, 4)])
def test_longer_windows_near_the_provided_cameras(first, last):
    x, Rg, Tg = window(first, last)
    r = subsfm.small_baseline(x)
    assert r.status == 0 and r.motion in ("general", "planar")
    assert subsfm.rotation_error_mean(Rg, r.R) < 0.05
    assert subsfm.translation_error(Tg, r.T) < 1.0
    assert r.cost_after <= r.cost_before


@pytest.mark.parametrize("first,last", [(0, 3), (0, 4)])
def test_the_answer_is_the_unconstrained_optimum(first, last):
    # the answer is the unconstrained re-projection optimum whatever type is detected
    # (corridor 0-4: planar detected; the planar fit was returned before and an
    # unconstrained refinement from it lowered F by 0.2%): refining it without
    # constraints leaves F where it is
    x, Rg, Tg = window(first, last)
    r = subsfm.small_baseline(x, robust=False)
    assert r.status == 0 and r.answer_motion == "general"
    out = subsfm.refine(x, r.R, r.T, Z=r.Z, max_iterations=50)
    assert out.cost >= (1.0 - 1e-6) * r.cost_after


@pytest.mark.parametrize("first,last", [(0, 2), (2, 4), (0, 4)])
def test_suspects_that_do_not_move_the_answer_leave_the_all_track_optimum(first, last):
    # the outlier test fires on these real windows (their residuals are heavier-tailed
    # than Gaussian) and the robust stage sets 11-16% of the tracks aside, but without
    # them the inliers' fit improves by less than their noise allows (sb_robust_keep.c):
    # the default returns the all-track optimum, the same bits as robust=False, with the
    # set-aside tracks marked as suspects (corridor 2-4 had been 0.021 deg off with the
    # robust answer against the optimum's 0.009)
    x, Rg, Tg = window(first, last)
    d = subsfm.small_baseline(x)
    o = subsfm.small_baseline(x, robust=False)
    assert d.stages & subsfm.lib.SUBSFM_SB_STAGE_SUSPECTS
    assert not d.stages & subsfm.lib.SUBSFM_SB_STAGE_OUTLIERS
    for a, b in ((d.R, o.R), (d.T, o.T), (d.Z, o.Z)):
        assert (a == b).all()
    assert d.residual == o.residual and d.hypotheses >= 3
    assert 0 < (~d.inliers).sum() < 0.2 * x.shape[1]
