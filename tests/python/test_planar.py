"""The planar-motion methods of paper 000 section 3 (single b, multiple b,
intersection, hybrid, a known normal) through subsfm.small_baseline."""
import numpy as np
import pytest

import subsfm
from subsfm import eval as ev
from subsfm import small_baseline

PLANAR_METHODS = ["single_b", "multiple_b", "intersection", "hybrid"]


def errors(sc, r):
    return (ev.rotation_error_mean(sc.R, r.R), ev.translation_error(sc.T, r.T),
            ev.depth_error(sc.Z, r.Z), ev.normal_error(sc.normal, r.normal))


@pytest.mark.parametrize("method", PLANAR_METHODS)
@pytest.mark.parametrize("tau", [0.1, 0.35, 0.6])
def test_noise_free_planar_scenes_are_recovered(method, tau):
    sc = ev.scene_small_baseline(motion="planar", tau=tau, seed=int(tau * 100))
    r = small_baseline(sc.x, method=method)
    assert r.motion == "planar" and r.method == method and r.converged
    assert max(errors(sc, r)) < 1e-6
    # the documented normal: unit, largest-magnitude component positive
    assert r.normal.shape == (3,)
    assert abs(np.linalg.norm(r.normal) - 1.0) < 1e-12
    assert r.normal[np.argmax(np.abs(r.normal))] > 0


@pytest.mark.parametrize("method", ["multiple_b", "intersection", "hybrid"])
def test_paper_iteration_without_refit(method):
    sc = ev.scene_small_baseline(motion="planar", tau=(0.2, 0.3), seed=3)
    r = small_baseline(sc.x, method=method, refit_steps=0)
    assert max(errors(sc, r)) < 1e-6


def test_known_normal_and_auto():
    sc = ev.scene_small_baseline(motion="planar", tau=(0.2, 0.3), seed=4)
    r = small_baseline(sc.x, method="hybrid", known_normal=-2.0 * sc.normal)
    assert max(errors(sc, r)) < 1e-6
    assert abs(abs(r.normal @ sc.normal) - 1.0) < 1e-12
    r = small_baseline(sc.x)  # default solve: planar chosen, started (nf >= 4) by linear_motion
    assert r.motion == "planar" and r.method == "linear_motion"
    assert small_baseline(sc.x, motion="planar").method == "hybrid"  # forced: method AUTO is hybrid
    assert max(errors(sc, r)) < 1e-6


def test_one_pixel_noise_is_close():
    sc = ev.scene_small_baseline(motion="planar", tau=(0.2, 0.3), noise_px=1.0, seed=5)
    r = small_baseline(sc.x, method="hybrid")
    rot, tr, dep, nrm = errors(sc, r)
    assert rot < 1.0 and tr < 20.0 and nrm < 20.0


def test_the_inputs_are_not_modified():
    sc = ev.scene_small_baseline(motion="planar", tau=(0.1, 0.2), noise_px=1.0, seed=6)
    x = sc.x.copy()
    n = sc.normal.copy()
    small_baseline(x, method="multiple_b", known_normal=n)
    assert np.array_equal(x, sc.x) and np.array_equal(n, sc.normal)


def test_bad_planar_input():
    sc = ev.scene_small_baseline(motion="planar", tau=(0.1, 0.2), seed=7)
    with pytest.raises(ValueError):
        small_baseline(sc.x, method="planar_magic")
    with pytest.raises(ValueError):
        small_baseline(sc.x, method="hybrid", known_normal=[0.0, 1.0])
    for kw in ({"multiple_b_count": 0}, {"multiple_b_count": 17}, {"multiple_b_alpha_deg": 0.0},
               {"multiple_b_alpha_deg": 90.0}, {"known_normal": [0.0, 0.0, 0.0]},
               {"known_normal": [np.nan, 0.0, 1.0]}, {"motion": "general"}):
        with pytest.raises(subsfm.Error) as e:
            small_baseline(sc.x, method="hybrid", **kw)
        assert e.value.status == subsfm.lib.SUBSFM_ERR_BAD_OPTION
    with pytest.raises(subsfm.Error) as e:  # planar methods need 9 points
        small_baseline(sc.x[:, :8], method="hybrid")
    assert e.value.status == subsfm.lib.SUBSFM_ERR_BAD_SIZE
    with pytest.raises(subsfm.Error) as e:  # planar motion needs 3 frames
        small_baseline(sc.x[:2], method="hybrid")
    assert e.value.status == subsfm.lib.SUBSFM_ERR_BAD_SIZE


def test_collinear_translations_never_give_nan():
    sc = ev.scene_small_baseline(motion="linear", tau=(0.2, 0.3), seed=8)
    for method in PLANAR_METHODS:
        try:
            r = small_baseline(sc.x, method=method)
        except subsfm.Error as e:
            assert e.status in (subsfm.lib.SUBSFM_ERR_DEGENERATE, subsfm.lib.SUBSFM_ERR_RANK_DEFICIENT,
                                subsfm.lib.SUBSFM_ERR_NO_CONVERGENCE)
            continue
        assert np.isfinite(r.R).all() and np.isfinite(r.T).all() and np.isfinite(r.Z).all()
        assert np.isfinite(r.normal).all()


def test_auto_with_eight_points_falls_back_to_linear_motion():
    """The planar methods need 9 points; with 8 (SUBSFM_SB_MIN_POINTS) a window that
    motion="auto" finds planar is solved by the linear-motion algorithm on the two
    leading singular vectors, not refused."""
    for seed in range(5):
        sc = ev.scene_small_baseline(np=8, motion="planar", tau=(0.2, 0.3), seed=seed)
        r = small_baseline(sc.x)
        assert r.motion == "planar" and r.method == "linear_motion"
        assert ev.rotation_error_mean(sc.R, r.R) < 1e-6
        assert ev.translation_error(sc.T, r.T) < 1e-6
