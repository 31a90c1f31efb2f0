"""subsfm.io: track formats, VGG readers, camera conventions, writers; each bad
file gets a FormatError naming the file and the line."""

import numpy as np
import pytest

import subsfm
import subsfm.io as sio


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_text_format_with_comments_and_missing_entries(tmp_path):
    p = _write(tmp_path, "t.txt", "# a comment\n\n0 7 1.5 2.5  # trailing comment\n"
                                  "0 3 10 20\n1 7 1.25 2.75\n2 3 11 21\n2 7 1 2\n")
    t = sio.read_tracks(p)
    assert list(t.frames) == [0, 1, 2] and list(t.ids) == [3, 7]
    assert t.seen.tolist() == [[True, True], [False, True], [True, True]]
    assert np.isnan(t.uv[1, 0]).all() and t.uv[1, 1].tolist() == [1.25, 2.75]
    uv, ids = t.window(0, 2)        # only track 7 is complete
    assert uv.shape == (3, 1, 2) and ids.tolist() == [7]
    out = tmp_path / "back.txt"
    sio.write_tracks(out, t)
    t2 = sio.read_tracks(out)
    assert np.array_equal(t2.seen, t.seen) and np.array_equal(t2.uv[t.seen], t.uv[t.seen])


@pytest.mark.parametrize("text, message", [
    ("0 1 2.0\n", r"t.txt:1: 3 columns, expected 4 \(frame track u v\)"),
    ("0 1 2 3\n0 oops 1 2\n", r"t.txt:2: track 'oops' is not an integer"),
    ("0 1 2 3\n1.5 1 1 2\n", r"t.txt:2: frame '1.5' is not an integer"),
    ("0 1 2 x\n", r"t.txt:1: v 'x' is not a number"),
    ("0 1 nan 3\n", r"t.txt:1: u 'nan' is not finite \(leave a missing observation out\)"),
    ("0 1 2 3\n# c\n0 1 4 5\n", r"t.txt:3: frame 0 track 1 observed twice \(first on line 1\)"),
    ("# nothing\n", r"t.txt: no observations"),
])
def test_text_format_errors_name_file_and_line(tmp_path, text, message):
    p = _write(tmp_path, "t.txt", text)
    with pytest.raises(sio.FormatError, match=message) as e:
        sio.read_tracks(p)
    assert e.value.path == str(p)


def test_csv_and_npz(tmp_path):
    p = _write(tmp_path, "t.csv", "# c\nu,v,frame,track,extra\n1,2,0,5,x\n3,4,1,5,y\n")
    t = sio.read_tracks(p)
    assert t.frames.tolist() == [0, 1] and t.uv[:, 0].tolist() == [[1, 2], [3, 4]]
    with pytest.raises(sio.FormatError, match=r"t2.csv:1: the header lacks column\(s\) track"):
        sio.read_tracks(_write(tmp_path, "t2.csv", "frame,u,v\n0,1,2\n"))
    with pytest.raises(sio.FormatError, match=r"t3.csv:3: u 'a' is not a number"):
        sio.read_tracks(_write(tmp_path, "t3.csv", "frame,track,u,v\n0,1,2,3\n1,1,a,3\n"))
    n = tmp_path / "t.npz"
    np.savez(n, frame=np.array([0, 1]), track=np.array([5, 5]), u=[1.0, 3.0], v=[2.0, 4.0])
    assert np.array_equal(sio.read_tracks(n).uv, t.uv)
    np.savez(n, frame=np.array([0, 1]), track=np.array([5, 5]), u=[1.0, np.nan], v=[2.0, 4.0])
    with pytest.raises(sio.FormatError, match=r"t.npz: u or v not finite at index 1"):
        sio.read_tracks(n)


def _vgg_folder(tmp_path, mirrored=True):
    """Two cameras and three points in the VGG layout (bt.000.P, ...)."""
    K = sio.intrinsics(500, 510, 250, 240)
    R1 = subsfm.scene_small_baseline(seed=2).R[3]
    P = [sio.compose_P(K, np.eye(3), [0, 0, 0]), sio.compose_P(K, R1, [0.3, 0.1, 0.05])]
    X = np.array([[0.1, 0.2, 5.0], [-0.3, 0.1, 6.0], [0.2, -0.2, 4.0]])
    M3, M4 = np.diag([1, 1, -1.0]), np.diag([1, 1, -1.0, 1])
    if mirrored:  # the world frame of the corridor and house sets
        P = [p @ M4 for p in P]
        X = X @ M3
    for i, p in enumerate(P):
        np.savetxt(tmp_path / ("bt.%03d.P" % i), p)
        u = np.hstack([X, np.ones((3, 1))]) @ p.T
        np.savetxt(tmp_path / ("bt.%03d.corners" % i), u[:, :2] / u[:, 2:])
    (tmp_path / "bt.nview-corners").write_text("0 0\n1 *\n2 2\n")
    np.savetxt(tmp_path / "bt.p3d", X)
    return K, P, X


def test_vgg_folder_with_mirrored_world(tmp_path):
    K, P, X = _vgg_folder(tmp_path)
    s = sio.read_vgg(tmp_path)
    assert s.mirrored and s.tracks.seen.tolist() == [[True, True, True], [True, False, True]]
    Kd, R, t = sio.decompose_P(s.P[1])
    assert np.allclose(Kd, K) and np.isclose(np.linalg.det(R), 1.0)
    # the fixed frame projects the same and every point is in front
    Xh = np.hstack([s.points, np.ones((3, 1))])
    assert np.all(Xh @ s.P[0][2] > 0)
    (tmp_path / "bt.nview-corners").write_text("0 0\n1 *\n2 9\n")
    with pytest.raises(sio.FormatError, match=r"bt.nview-corners:3: frame 1: corner index 9 out of "
                                              r"range \(bt.001.corners has 3 corners\)"):
        sio.read_vgg(tmp_path)
    (tmp_path / "bt.nview-corners").write_text("0 0\n1 x\n2 2\n")
    with pytest.raises(sio.FormatError, match=r"bt.nview-corners:2: corner index 'x' is not an integer"):
        sio.read_vgg(tmp_path)
    (tmp_path / "bt.nview-corners").write_text("0 0\n1 * 4\n")
    with pytest.raises(sio.FormatError, match=r"bt.nview-corners:2: 3 columns, expected 2"):
        sio.read_vgg(tmp_path)
    (tmp_path / "bt.001.corners").write_text("1 2\n3 4 5\n")
    with pytest.raises(sio.FormatError, match=r"bt.001.corners:2: 3 columns, expected 2"):
        sio.read_corners(tmp_path / "bt.001.corners")


def test_viff_with_missing_marker(tmp_path):
    p = _write(tmp_path, "viff.xy", "1 2 3 4 -1 -1\n-1 -1 5 6 7 8\n")
    t = sio.read_viff(p)
    assert t.seen.tolist() == [[True, False], [True, True], [False, True]]
    assert t.window(1, 1)[0].shape == (1, 2, 2)
    with pytest.raises(sio.FormatError, match=r"viff.xy:2: 5 columns, expected 6"):
        sio.read_viff(_write(tmp_path, "viff.xy", "1 2 3 4 -1 -1\n1 2 3 4 5\n"))


def test_camera_conventions_both_ways():
    s = subsfm.scene_small_baseline(seed=5)
    # world = frame 2 of the scene: pick any world pose of frame 0
    R0 = s.R[2]
    t0 = np.array([0.4, -0.2, 1.0])
    R, t = sio.from_window(s.R, s.T, R0, t0)
    Kx = sio.intrinsics(400, 420, 300, 200, skew=1.5)
    P = np.stack([sio.compose_P(Kx, R[i], t[i]) for i in range(len(R))])
    K, Rd, td = sio.decompose_cameras(-3.0 * P)     # any scale and sign of P
    assert np.allclose(K, Kx) and np.allclose(Rd, R) and np.allclose(td, t)
    X0 = sio.points_frame0(s.x, s.Z)                # frame-0 coordinates
    Xw = (X0 - t0) @ R0                              # world points
    Rw, Tw, Z = sio.to_window(Rd, td, Xw)
    assert np.allclose(Rw, s.R, atol=1e-12) and np.allclose(Tw, s.T, atol=1e-12)
    assert np.allclose(Z, s.Z)
    # normalise pixels of the composed cameras: back to the scene's x
    uh = np.einsum("fij,pj->fpi", P, np.hstack([Xw, np.ones((len(Xw), 1))]))
    u = uh[..., :2] / uh[..., 2:]
    assert np.allclose(sio.normalize(u, K), s.x, atol=1e-12)
    Xt = sio.triangulate(P, u)
    assert np.allclose(sio.dehomogenize(Xt), Xw, atol=1e-9)


def test_writers(tmp_path):
    s = subsfm.scene_small_baseline(seed=5)
    sio.write_poses_json(tmp_path / "p.json", s.R, s.T, frames=range(10, 18), extra={"a": 1})
    frames, R, T, doc = sio.read_poses_json(tmp_path / "p.json")
    assert frames.tolist() == list(range(10, 18)) and np.array_equal(R, s.R) and doc["a"] == 1
    assert "frame 0 of the window is the reference" in doc["convention"]
    sio.write_poses_csv(tmp_path / "p.csv", s.R, s.T)
    lines = (tmp_path / "p.csv").read_text().splitlines()
    assert lines[0].startswith("# subsfm window convention") and lines[1].startswith("frame,r11")
    back = np.loadtxt(tmp_path / "p.csv", delimiter=",", skiprows=2)
    assert np.array_equal(back[:, 1:10].reshape(-1, 3, 3), s.R)
    sio.write_ply(tmp_path / "p.ply", np.vstack([sio.points_frame0(s.x, s.Z), [np.nan] * 3]))
    text = (tmp_path / "p.ply").read_text().splitlines()
    assert text[:3] == ["ply", "format ascii 1.0", "element vertex %d" % len(s.Z)]
    assert len(text) == 7 + len(s.Z)


def test_result_points():
    s = subsfm.scene_small_baseline(seed=6)
    r = subsfm.small_baseline(s.x)
    X = r.points(s.x)
    assert X.shape == (20, 3) and np.allclose(X[:, 2], r.Z)
    assert np.allclose(X[:, :2], s.x[0] * r.Z[:, None])
    u, _, _ = subsfm.scene_projective(n=15, m=5, seed=2)
    p = subsfm.projective(u)
    assert np.allclose(p.points(), sio.dehomogenize(p.X))
