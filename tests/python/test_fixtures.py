"""Real data on a fresh clone: the VGG windows of tests/fixtures (README there
credits the source), checked against the provided cameras within the accuracy
the README states (corridor 0-4: rotation < 0.05, translation < 0.5 degrees,
residual < 1 px; measured with the default solve, which chooses planar: 0.0198, 0.194,
0.562 px; forced general: 0.0198, 0.189, 0.558 px)."""
import pathlib

import numpy as np
import pytest

import subsfm
import subsfm.io as sio
from subsfm.cli import provided_sigma_hat

FIXTURES = pathlib.Path(__file__).resolve().parents[1] / "fixtures"


def corridor_window(first, last):
    tracks = sio.read_tracks(FIXTURES / "corridor" / "tracks.txt")
    ids, P = sio.read_camera_dir(FIXTURES / "corridor" / "cameras")
    pid, points = sio.read_points(FIXTURES / "corridor" / "points.txt")
    uv, track_ids = tracks.window(first, last)
    where = {t: k for k, t in enumerate(pid.tolist())}
    X = points[[where[t] for t in track_ids.tolist()]]
    P, X, mirrored = sio.unmirror(P[first:last + 1], X)
    K, R, t = sio.decompose_cameras(P)
    return uv, K, R, t, X, mirrored


def test_corridor_window_against_the_provided_cameras():
    uv, K, R, t, X, mirrored = corridor_window(0, 4)
    assert mirrored and uv.shape == (5, 269, 2)
    x = sio.normalize(uv, K)
    Rg, Tg, Zg = sio.to_window(R, t, X)
    # the provided cameras re-project the provided points to the data's 0.55 px level
    focal = float(np.mean(K[:, 0, 0]))
    assert subsfm.reprojection_rms(x, Rg, Tg, Zg) * focal < 0.7
    r = subsfm.small_baseline(x)
    # forward motion on a floor: the default solve may call it planar (issue 11)
    assert r.motion in ("general", "planar") and r.status == 0
    assert subsfm.rotation_error_mean(Rg, r.R) < 0.05
    assert subsfm.translation_error(Tg, r.T) < 0.5
    assert subsfm.depth_error(Zg, r.Z) < 10.0
    assert r.residual * focal < 1.0


def test_corridor_short_tracks_are_left_out_of_longer_windows():
    tracks = sio.read_tracks(FIXTURES / "corridor" / "tracks.txt")
    assert tracks.n_tracks == 309 and tracks.window(0, 2)[0].shape[1] == 309
    assert tracks.window(0, 3)[0].shape[1] == 269
    with pytest.raises(ValueError, match=r"no frame 5 \(frames 0-4\)"):
        tracks.window(3, 5)


def test_dinosaur_window_like_for_like():
    tracks = sio.read_tracks(FIXTURES / "dinosaur" / "tracks.txt")
    uv, _ = tracks.window(21, 23)
    _, P = sio.read_camera_dir(FIXTURES / "dinosaur" / "cameras")
    p = subsfm.projective(uv)
    provided = provided_sigma_hat(P, uv)     # points from the window's own 3 views
    assert uv.shape == (3, 297, 2) and p.converged
    # measured 0.593 against 0.589: the factorization fits the window as the provided cameras do
    assert p.sigma_hat < 1.05 * provided
    q = subsfm.projective(uv, refine=True)
    assert q.sigma_hat <= provided
