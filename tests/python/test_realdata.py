"""Acceptance tests on real data (the Oxford VGG sets in $SUBSFM_DATA, loaded by
bench/datasets.py): the small-baseline solver on corridor windows against the provided
ground truth, the projective factorization and its refinement on dinosaur and model-house
windows against the provided cameras, and determinism. Skipped when the data folder is
absent. Figures measured at the commit that added this file (examples branch), one core.

Why these bounds. The provided corridor cameras re-project with 0.55 px RMS, i.e. about
0.39 px per coordinate, 7.9e-4 rad at f = 496 px. A first-order count for ~200 points
gives a rotation noise of a few 1e-3 degrees, but the ground truth carries an error of its
own of the same origin, so the useful floor is measured instead: the re-projection error
minimised from the ground truth itself (subsfm.refine started at the provided cameras)
lands 0.020-0.050 degrees (rotation) and 0.17-0.37 degrees (translation direction) away
from the ground truth on the 5-frame windows. The solver reaches that floor (its errors
below, ratios 0.82-1.02 to the floor); the bounds are twice its worst window."""
import pathlib
import sys

import numpy as np
import pytest

import subsfm
import subsfm.io

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "bench"))
import datasets  # noqa: E402

pytestmark = pytest.mark.skipif(datasets.data_dir() is None,
                                reason="needs the full Oxford VGG data sets: set SUBSFM_DATA to their folder (bench/datasets.py names the files); tests/fixtures covers corridor 0-4 and dinosaur 21-23 without them")

# Every window of 5 consecutive corridor frames (7 windows, 145-269 complete tracks, tau
# 0.27-0.34). motion="auto" with the noise estimated from s4 (nf >= 5). Measured:
#   start          0       1       2       3       4       5       6
#   motion         general general planar  planar  general planar  planar
#   rotation deg   0.0198  0.0236  0.0251  0.0367  0.0278  0.0413  0.0333   (worst 0.0413)
#   transl. deg    0.189   0.152   0.184   0.219   0.186   0.338   0.295    (worst 0.338)
#   residual px    0.56    0.46    0.56    0.48    0.50    0.50    0.56
#   floor (refine from the GT): rotation 0.020-0.050, translation 0.17-0.37
CORRIDOR_ROTATION_BOUND_DEG = 0.085     # 2 x 0.0413
CORRIDOR_TRANSLATION_BOUND_DEG = 0.70   # 2 x 0.338
# A converged window re-projects with 0.3-0.6 px; every wrong answer measured on windows
# of 3-6 frames (examples/corridor.py: rotation errors 0.4-5 degrees) had more than 1.5 px.
CORRIDOR_RESIDUAL_REJECT_PX = 1.0


def corridor_window(start, nf):
    w = datasets.window("corridor", start, nf)
    return w, float(np.mean(w.K[:, 0, 0]))


@pytest.mark.parametrize("start", range(7))
def test_corridor_five_frame_windows_reach_the_ground_truth(start):
    w, focal = corridor_window(start, 5)
    r = subsfm.small_baseline(w.x, motion="auto")
    assert r.status == 0 and r.converged
    assert r.motion in ("general", "planar")
    assert subsfm.rotation_error_mean(w.R, r.R) < CORRIDOR_ROTATION_BOUND_DEG
    assert subsfm.translation_error(w.T, r.T) < CORRIDOR_TRANSLATION_BOUND_DEG
    assert r.residual * focal < CORRIDOR_RESIDUAL_REJECT_PX


@pytest.mark.parametrize("start,nf", [(4, 4), (6, 4), (5, 6)])
def test_corridor_wrong_answers_show_in_the_residual(start, nf):
    """Windows where motion="auto" is known to go wrong (4-7 and 6-9: the general solver
    stops 4-5 degrees off with 2.3-2.8 px; 5-10: detected linear, 0.39 degrees, 1.7 px).
    Whatever the solver returns, an answer far from the truth must be visible to a caller
    without ground truth: good enough, or a residual above the reject threshold."""
    w, focal = corridor_window(start, nf)
    r = subsfm.small_baseline(w.x, motion="auto")
    good = (subsfm.rotation_error_mean(w.R, r.R) < CORRIDOR_ROTATION_BOUND_DEG
            and subsfm.translation_error(w.T, r.T) < CORRIDOR_TRANSLATION_BOUND_DEG)
    assert good or r.residual * focal > CORRIDOR_RESIDUAL_REJECT_PX


def reprojection_sigma_hat(u, P, X):
    """(41) of paper 001 for cameras P (m,3,4) and points X (4,n): sqrt(SSE / d), pixels."""
    m, n = u.shape[0], u.shape[1]
    h = np.einsum("mij,jn->mni", P, X)
    r = h[..., :2] / h[..., 2:3] - u
    return float(np.sqrt(np.sum(r * r) / (2 * m * n - 3 * n - 11 * m + 15)))


# (dataset, start, frames): for 3, 5 and 8 dinosaur images and 3 and 5 house images, the
# window with the most complete tracks. Measured sigma-hat (px), provided cameras /
# factorization / after refine_projective:
#   dinosaur 21-23 (297 tracks)  1.123 / 0.593 / 0.583
#   dinosaur 20-24 (137)         0.637 / 0.338 / 0.319
#   dinosaur 17-24 (43)          1.017 / 0.392 / 0.365
#   house     2-4  (344)         0.708 / 0.287 / 0.241
#   house     0-4  (182)         0.517 / 0.434 / 0.392
# factorization / provided: 0.38-0.84, but "provided" there uses points triangulated from
# every view of each track (or the house's given points): not like for like. With the
# points triangulated from the window's own views the provided cameras give 0.589, 0.330,
# 0.427, 0.341, 0.595: factorization / provided 0.73-1.02 (docs/examples.md).
PROJECTIVE_WINDOWS = [("dinosaur", 21, 3), ("dinosaur", 20, 5), ("dinosaur", 17, 8),
                      ("model_house", 2, 3), ("model_house", 0, 5)]
PROJECTIVE_FACTOR = 1.2  # sigma-hat < 1.2 x the provided cameras' (worst measured ratio 0.84)


@pytest.mark.parametrize("name,start,nf", PROJECTIVE_WINDOWS)
def test_projective_sigma_hat_below_the_provided_cameras(name, start, nf):
    w = datasets.window(name, start, nf)
    given = reprojection_sigma_hat(w.u, w.P, w.X.T)
    r = subsfm.projective(w.u)
    assert np.isfinite(r.sigma_hat) and r.sigma_hat > 0
    assert r.sigma_hat < PROJECTIVE_FACTOR * given
    local = reprojection_sigma_hat(w.u, w.P, subsfm.io.triangulate(w.P, w.u))
    assert r.sigma_hat < 1.05 * local  # like for like, measured ratio 0.73-1.02
    # the cameras and points it returns re-project as sigma-hat says (within 1%)
    assert reprojection_sigma_hat(w.u, r.P, r.X) == pytest.approx(r.sigma_hat, rel=0.01)
    f = subsfm.refine_projective(w.u, r.P, r.X)
    refined = reprojection_sigma_hat(w.u, f.P, f.X)
    assert refined < r.sigma_hat  # measured: 2-16% lower
    assert refined == pytest.approx(np.sqrt(f.cost / (2 * nf * w.n_points - 3 * w.n_points
                                                      - 11 * nf + 15)), rel=1e-9)


def test_real_windows_are_deterministic():
    w, _ = corridor_window(5, 5)
    a = subsfm.small_baseline(w.x, motion="auto")
    b = subsfm.small_baseline(w.x, motion="auto")
    assert np.array_equal(a.R, b.R) and np.array_equal(a.T, b.T) and np.array_equal(a.Z, b.Z)
    assert a.motion == b.motion and a.iterations == b.iterations
    v = datasets.window("dinosaur", 17, 8)
    p = subsfm.projective(v.u)
    q = subsfm.projective(v.u)
    assert np.array_equal(p.P, q.P) and np.array_equal(p.X, q.X) and p.sigma_hat == q.sigma_hat
    f = subsfm.refine_projective(v.u, p.P, p.X)
    g = subsfm.refine_projective(v.u, q.P, q.X)
    assert np.array_equal(f.P, g.P) and np.array_equal(f.X, g.X)



def test_three_frame_window_does_not_depend_on_the_workspace_contents(monkeypatch):
    """The same input gives the same answer whatever the caller's workspace held before
    (subsfm.h, Determinism). The shim's workspace is uninitialised memory; here it is
    filled with 0x00 and then with 0x55 bytes."""
    import subsfm.smallbase
    from subsfm import _lib
    w, _ = corridor_window(2, 3)
    answers = []
    for byte in (0x00, 0x55):
        def filled(nbytes, byte=byte):
            buf, ptr = _lib.workspace(nbytes)
            buf[:] = byte
            return buf, ptr
        monkeypatch.setattr(subsfm.smallbase, "workspace", filled)
        answers.append(subsfm.small_baseline(w.x, motion="auto"))
    a, b = answers
    assert a.motion == b.motion
    assert np.array_equal(a.R, b.R) and np.array_equal(a.T, b.T) and np.array_equal(a.Z, b.Z)


@pytest.mark.parametrize("start,seed", [(3, 1), (3, 2), (6, 4), (6, 5), (6, 7)])
def test_corridor_planar_solve_leaves_a_wrong_basin(start, seed):
    """The seed sets the phase of the cone of b's; with these seeds the forced planar
    solve of these 5-frame windows ended at 3.3-3.5 px, 6 degrees off in rotation (the
    corridor's motion is nearly linear: the plane is barely determined). A converged
    residual above the misfit bound now restarts from other phases (measured over seeds
    0-7 of windows 0-6: 42 of 56 solves reached the ground truth before, 55 after)."""
    w, focal = corridor_window(start, 5)
    r = subsfm.small_baseline(w.x, motion="planar", seed=seed)
    assert r.status == 0
    assert r.residual * focal < CORRIDOR_RESIDUAL_REJECT_PX
    assert subsfm.rotation_error_mean(w.R, r.R) < CORRIDOR_ROTATION_BOUND_DEG
    assert subsfm.translation_error(w.T, r.T) < CORRIDOR_TRANSLATION_BOUND_DEG


def test_corridor_planar_restarts_are_the_callers_choice():
    """planar_restarts=0 bounds the time and keeps the first basin (window 6, seed 5:
    the wrong one; seed 4's first solve never converges and ends in either basin
    depending on rounding); out of range is refused."""
    w, focal = corridor_window(6, 5)
    r = subsfm.small_baseline(w.x, motion="planar", seed=5, planar_restarts=0)
    assert r.residual * focal > 2.0
    with pytest.raises(subsfm.Error):
        subsfm.small_baseline(w.x, motion="planar", planar_restarts=33)
    with pytest.raises(subsfm.Error):
        subsfm.small_baseline(w.x, motion="planar", planar_restarts=-1)
