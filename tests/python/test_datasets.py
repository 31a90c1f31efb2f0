"""The dataset loaders of bench/datasets.py (numpy only): they reproduce the counts and
the ground-truth reprojection RMS of the data folder's INDEX.md, the mirror fix gives
right-handed cameras, and the conversion to the subsfm convention satisfies equation (1)
of paper 000 on the ground truth. Skipped when the data folder is absent."""
import pathlib
import sys

import numpy as np
import pytest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "bench"))
import datasets  # noqa: E402

needs_data = pytest.mark.skipif(datasets.data_dir() is None,
                                reason="needs the full Oxford VGG data sets: set SUBSFM_DATA to their folder (bench/datasets.py names the files); tests/fixtures covers corridor 0-4 and dinosaur 21-23 without them")

# INDEX.md: frames, 3D points / tracks, observations, tracks complete over all frames.
COUNTS = {"corridor": (11, 737, 4035, 104), "model_house": (10, 672, 2846, 7),
          "dinosaur": (36, 4983, 16432, 0), "merton_college_1": (3, 717, 1675, 241),
          "merton_college_2": (3, 475, 1117, 167), "merton_college_3": (3, 575, 1277, 137),
          "university_library": (3, 667, 1416, 82), "wadham_college": (5, 1331, 3019, 14)}


def random_rotation(rng):
    q = rng.normal(size=4)
    a, b, c, d = q / np.linalg.norm(q)
    return np.array([[a*a + b*b - c*c - d*d, 2*(b*c - a*d), 2*(b*d + a*c)],
                     [2*(b*c + a*d), a*a - b*b + c*c - d*d, 2*(c*d - a*b)],
                     [2*(b*d - a*c), 2*(c*d + a*b), a*a - b*b - c*c + d*d]])


def test_rq_camera_recovers_a_synthetic_camera():
    rng = np.random.default_rng(1)
    for sign in (1.0, -1.0):
        K = np.array([[800.0, 3.0, 320.0], [0.0, 780.0, 240.0], [0.0, 0.0, 1.0]])
        R = random_rotation(rng)
        t = rng.normal(size=3)
        P = sign * 2.5 * K @ np.hstack([R, t[:, None]])
        K2, R2, t2, s = datasets.rq_camera(P)
        assert np.allclose(K2, K, atol=1e-9) and np.allclose(R2, R, atol=1e-12)
        assert np.allclose(t2, t, atol=1e-12)
        assert np.isclose(s, sign * 2.5)


def test_data_dir_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("SUBSFM_DATA", str(tmp_path / "absent"))
    assert datasets.data_dir() is None
    monkeypatch.setenv("SUBSFM_DATA", str(tmp_path))
    assert datasets.data_dir() == tmp_path
    with pytest.raises(KeyError):
        datasets.canonical_name("no_such_set")


@needs_data
@pytest.mark.parametrize("name", datasets.NAMES)
def test_counts_and_gt_reprojection_rms_match_index(name):
    seq = datasets.load(name)
    m, n, obs, complete = COUNTS[name]
    assert (seq.n_frames, seq.n_points, int(seq.seen.sum())) == (m, n, obs)
    assert int(np.all(seq.seen, axis=0).sum()) == complete
    assert np.all(np.isnan(seq.uv[~seq.seen])) and np.all(np.isfinite(seq.uv[seq.seen]))
    assert seq.reprojection_rms() == pytest.approx(datasets.INDEX_RMS[name], rel=0.02)


@needs_data
@pytest.mark.parametrize("name", datasets.NAMES)
def test_rq_gives_proper_cameras_with_every_point_in_front(name):
    seq = datasets.load(name)
    for i in range(seq.n_frames):
        K, R = seq.K[i], seq.R[i]
        assert np.allclose(np.tril(K, -1), 0) and np.all(np.diag(K) > 0) and K[2, 2] == 1
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
        KRt = K @ np.hstack([R, seq.t[i][:, None]])
        assert np.allclose(KRt / np.linalg.norm(KRt), seq.P[i] / np.linalg.norm(seq.P[i]),
                           atol=1e-12)
        depth = (seq.X[seq.seen[i]] @ R.T + seq.t[i])[:, 2]
        assert np.all(depth > 0)


@needs_data
@pytest.mark.parametrize("name", ["corridor", "model_house"])
def test_mirror_fix_makes_the_world_frame_right_handed(name):
    raw = datasets.load(name, mirror_fix=False)
    fixed = datasets.load(name)
    assert fixed.mirrored and not raw.mirrored
    assert all(np.linalg.det(p[:, :3]) < 0 for p in raw.P)
    assert all(np.linalg.det(p[:, :3]) > 0 for p in fixed.P)
    # every projection is unchanged by the fix
    assert fixed.reprojection_rms() == pytest.approx(raw.reprojection_rms(), rel=1e-12)
    assert np.allclose(fixed.X[:, 2], -raw.X[:, 2])


@needs_data
def test_per_frame_calibration_matches_source_md():
    K = datasets.load("corridor").K
    assert [K[0, 0, 0], K[0, 1, 1], K[0, 0, 1], K[0, 0, 2], K[0, 1, 2]] == pytest.approx(
        [495.23, 496.92, -1.75, 272.50, 279.98], abs=0.01)
    assert K[10, 0, 0] == pytest.approx(517.82, abs=0.01)
    K = datasets.load("model_house").K
    assert K[9, 0, 1] == pytest.approx(-25.75, abs=0.01)


@needs_data
def test_complete_windows_match_source_md():
    seq = datasets.load("corridor")
    first = [int(np.all(seq.seen[:k], axis=0).sum()) for k in range(2, 12)]
    assert first == [409, 409, 269, 269, 199, 199, 149, 149, 104, 104]
    dino = dict(datasets.complete_windows(datasets.load("dinosaur"), 3))
    assert max(dino, key=dino.get) == 21 and dino[21] == 297  # frames 22-24, 1-based
    assert datasets.complete_windows(datasets.load("model_house"), 10) == [(0, 7)]
    with pytest.raises(ValueError):
        datasets.window(seq, 0, 11, min_points=105)
    with pytest.raises(ValueError):
        datasets.window(seq, 5, 7)


@needs_data
@pytest.mark.parametrize("name,start,nf", [("corridor", 2, 5), ("model_house", 0, 3),
                                           ("wadham_college", 0, 5),
                                           ("merton_college_1", 0, 3)])
def test_window_ground_truth_satisfies_equation_1(name, start, nf):
    seq = datasets.load(name)
    w = datasets.window(seq, start, nf)
    assert w.x.shape == (nf, w.n_points, 2) and w.u.shape == (nf, w.n_points, 2)
    assert np.array_equal(w.R[0], np.eye(3)) and np.array_equal(w.T[0], np.zeros(3))
    assert np.all(w.Z > 0)
    for R in w.R:
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
    # lambda x^i = R^i (x - T^i / Z) on the GT points, mapped through each K_i, is P_i X
    y = w.model_points()
    yh = np.concatenate([y, np.ones(y.shape[:2] + (1,))], axis=2)
    uk = np.einsum("fij,fpj->fpi", w.K, yh)
    uk = uk[..., :2] / uk[..., 2:3]
    for i in range(nf):
        assert np.allclose(uk[i], datasets.project(w.P[i], w.X), atol=1e-8)
    # and the measured points sit at the GT reprojection level from it (INDEX.md: < 1 px)
    rms = np.sqrt(np.mean(np.sum((uk - w.u) ** 2, axis=2)))
    assert rms < 2.0 * datasets.INDEX_RMS[name]
    # the normalised coordinates are K_i^-1 u, and frame-0 rays scaled by Z are the points
    xh = np.concatenate([w.x, np.ones(w.x.shape[:2] + (1,))], axis=2)
    assert np.allclose(np.einsum("fij,fpj->fpi", w.K, xh)[..., :2], w.u, atol=1e-9)
    x0 = xh[0] * w.Z[:, None]
    X0 = w.X[:, :3] @ seq.R[start].T + seq.t[start]
    ray_rms = np.sqrt(np.mean(np.sum((x0 - X0) ** 2, axis=1) / w.Z ** 2))
    assert ray_rms < 2.0 * datasets.INDEX_RMS[name] / w.K[0, 0, 0]
    # T^i is the centre of camera i in frame-0 coordinates
    c = seq.R[start] @ (seq.C[start + nf - 1] - seq.C[start])
    assert np.allclose(w.T[-1], c)


@needs_data
def test_dinosaur_window_is_projective_only():
    w = datasets.window("dinosaur", 21, 3)
    assert w.R is None and w.T is None and w.Z is None
    assert w.X.shape == (297, 4) and np.all(w.X[:, 3] == 1)
    assert w.P.shape == (3, 3, 4) and w.u.shape == (3, 297, 2)
    rms = np.sqrt(np.mean([np.sum((datasets.project(w.P[i], w.X) - w.u[i]) ** 2, axis=1)
                           for i in range(3)]))
    assert rms < 3.0
