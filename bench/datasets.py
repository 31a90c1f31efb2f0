"""Loaders for the real multi-frame datasets (Oxford VGG multi-view data) in the folder
$SUBSFM_DATA, for the benchmarks and the pytest suite. The files are read by subsfm.io
(a bad token or index is a FormatError naming the file and line); this module adds the
known folder names, caching, and windows with their ground truth.

    import datasets
    seq = datasets.load("corridor")          # one Sequence: P, X, observations, K, R, t, C
    for start, count in datasets.complete_windows(seq, 4):
        w = datasets.window(seq, start, 4)   # tracks complete in frames start..start+3
        w.x, w.R, w.T, w.Z                   # calibrated, subsfm convention (frame 0 = reference)
        w.u, w.P, w.X                        # pixels, cameras and points, for projective solvers

The data folder: $SUBSFM_DATA if set, else shared/data next to (or above) the checkout,
i.e. ../shared/data relative to the repository root. `data_dir()` returns None if it is
absent; `load()` then raises FileNotFoundError.

Conventions (the SOURCE.md of every folder describes the files):
- every `nview-corners` index is 0-based, `*` is missing; in the dinosaur's `viff.xy`,
  `-1 -1` is missing. Observations are stored frame-major, `uv[m][n][2]` pixels, NaN
  where point j is not seen in frame i, with the boolean mask `seen[m][n]`.
- House and corridor world frames are mirror images (det P[:, :3] < 0 while every point
  has w > 0); `load()` applies X -> diag(1,1,-1) X and P -> P diag(1,1,-1,1) unless told
  not to, which leaves every projection unchanged and makes det P[:, :3] > 0.
- K changes from frame to frame in every set: each frame is normalised with its own K_i
  from the RQ decomposition P_i ~ K_i [R_i | t_i] (K_i upper triangular with positive
  diagonal and K_i[2,2] = 1, det R_i = +1). Camera coordinates X_c = R_i X + t_i, the
  centre C_i = -R_i^T t_i.
- The dinosaur has no 3D points and its P form a projective (non-metric) reconstruction:
  `Sequence.X` holds a linear (DLT) triangulation from every view of each track and
  `Sequence.metric` is False, so `window()` gives no calibrated ground truth for it.

subsfm convention of a window (equation (1) of paper 000): frame 0 of the window is the
reference; lambda x^i = R^i (x - T^i / Z) with x = (x, y, 1) normalised coordinates in
frame 0, R^i = R_{s+i} R_s^T, T^i = R_s (C_{s+i} - C_s) the centre of camera i in frame-0
coordinates, Z_p the depth of point p in frame 0: camera-i coordinates are
R^i (X0_p - T^i) where X0_p = R_s X_p + t_s = Z_p x_p.

`python bench/datasets.py` prints a Markdown summary of every dataset.
"""
import os
import pathlib

import numpy as np

import subsfm.io as sio

# Folder name -> (file prefix, mirrored world frame). The prefix is what precedes the
# frame number and the shared files (bt.000.P, bt.nview-corners, bt.p3d).
_VGG = {
    "corridor": ("bt.", True),
    "model_house": ("house.", True),
    "merton_college_1": ("", False),
    "merton_college_2": ("", False),
    "merton_college_3": ("", False),
    "university_library": ("", False),
    "wadham_college": ("", False),
}
NAMES = ("corridor", "model_house", "dinosaur", "merton_college_1", "merton_college_2",
         "merton_college_3", "university_library", "wadham_college")
ALIASES = {"house": "model_house", "bt": "corridor", "dino": "dinosaur",
           "merton1": "merton_college_1", "merton2": "merton_college_2",
           "merton3": "merton_college_3", "library": "university_library",
           "wadham": "wadham_college"}

# GT reprojection RMS in pixels as stated by INDEX.md (dinosaur: after DLT triangulation).
INDEX_RMS = {"corridor": 0.554, "model_house": 0.625, "dinosaur": 1.762,
             "merton_college_1": 0.168, "merton_college_2": 0.225,
             "merton_college_3": 0.198, "university_library": 0.245,
             "wadham_college": 0.192}

MIRROR3, MIRROR4 = sio.vgg.MIRROR3, sio.vgg.MIRROR4  # the fix read_vgg applies


def data_dir():
    """The folder holding INDEX.md and one folder per dataset, or None if absent.
    $SUBSFM_DATA wins; otherwise shared/data in the checkout's parent or any ancestor."""
    env = os.environ.get("SUBSFM_DATA")
    if env:
        p = pathlib.Path(env)
        return p if p.is_dir() else None
    root = pathlib.Path(__file__).resolve().parent.parent
    for base in (root, *root.parents):
        cand = base / "shared" / "data"
        if (cand / "INDEX.md").is_file():
            return cand
    return None


def canonical_name(name):
    """Folder name of a dataset, accepting the short aliases (house, dino, ...)."""
    name = ALIASES.get(name, name)
    if name not in NAMES:
        raise KeyError("unknown dataset %r: one of %s" % (name, ", ".join(NAMES)))
    return name


def rq_camera(P):
    """P (3,4) -> (K, R, t, s) with P = s K [R | t], K upper triangular, positive
    diagonal, K[2,2] = 1, det R = +1, s a nonzero scale (negative if P's sign was
    flipped to make det P[:, :3] > 0): subsfm.io.decompose_P and the scale."""
    P = np.asarray(P, dtype=float)
    K, R, t = sio.decompose_P(P)
    return K, R, t, float(P[2, :3] @ R[2])


def project(P, X):
    """Pixels (n,2) of points X (n,3) or homogeneous (n,4) through P (3,4)."""
    X = np.asarray(X, dtype=float)
    if X.shape[1] == 3:
        X = np.hstack([X, np.ones((len(X), 1))])
    h = X @ P.T
    return h[:, :2] / h[:, 2:3]


def triangulate_dlt(P, uv, seen):
    """Linear DLT triangulation of every track: P (m,3,4), uv (m,n,2), seen (m,n).
    Returns homogeneous X (n,4) scaled to X[:,3] = 1 (NaN for tracks seen < 2 times).
    Rows u P3 - P1 and v P3 - P2 of each view, unweighted (as the data's SOURCE.md did)."""
    m, n = seen.shape
    A = np.zeros((n, 2 * m, 4))
    u = np.where(seen, uv[..., 0], 0.0).T  # (n, m)
    v = np.where(seen, uv[..., 1], 0.0).T
    w = seen.T.astype(float)
    A[:, 0::2, :] = (u[..., None] * P[None, :, 2, :] - P[None, :, 0, :]) * w[..., None]
    A[:, 1::2, :] = (v[..., None] * P[None, :, 2, :] - P[None, :, 1, :]) * w[..., None]
    X = np.linalg.svd(A)[2][:, -1, :]
    X = X / X[:, 3:4]
    X[seen.sum(axis=0) < 2] = np.nan
    return X


class Sequence:
    """One dataset. m frames, n tracks.

    name       folder name
    P          (m,3,4) cameras (mirror-fixed where needed); project homogeneous X to pixels
    X          (n,3) world points (mirror-fixed), or for the dinosaur the DLT triangulation
    given_points  True if X comes from the dataset, False if triangulated here
    uv         (m,n,2) pixel observations, NaN where missing
    seen       (m,n) bool
    K, R, t    (m,3,3), (m,3,3), (m,3): RQ decomposition P_i ~ K_i [R_i | t_i]
    C          (m,3) camera centres -R_i^T t_i
    mirrored   the mirror fix was applied
    metric     the cameras form a metric reconstruction (False for the dinosaur)
    """

    def __init__(self, name, P, X, uv, seen, mirrored, metric, given_points):
        self.name = name
        self.P = P
        self.X = X
        self.uv = uv
        self.seen = seen
        self.mirrored = mirrored
        self.metric = metric
        self.given_points = given_points
        m = len(P)
        self.K = np.empty((m, 3, 3))
        self.R = np.empty((m, 3, 3))
        self.t = np.empty((m, 3))
        for i in range(m):
            self.K[i], self.R[i], self.t[i], _ = rq_camera(P[i])
        self.C = -np.einsum("mji,mj->mi", self.R, self.t)

    @property
    def n_frames(self):
        return self.P.shape[0]

    @property
    def n_points(self):
        return self.uv.shape[1]

    def reprojection_residuals(self):
        """Pixel residuals (k,2) of every observation against P X, and the frame of each."""
        res, frames = [], []
        for i in range(self.n_frames):
            j = self.seen[i]
            res.append(self.uv[i, j] - project(self.P[i], self.X[j]))
            frames.append(np.full(j.sum(), i))
        return np.vstack(res), np.concatenate(frames)

    def reprojection_rms(self):
        r, _ = self.reprojection_residuals()
        r = r[np.all(np.isfinite(r), axis=1)]
        return float(np.sqrt(np.mean(np.sum(r * r, axis=1))))

    def __repr__(self):
        return "Sequence(%s: %d frames, %d tracks, %d observations)" % (
            self.name, self.n_frames, self.n_points, int(self.seen.sum()))


def _load_vgg(folder, name, mirror_fix):
    prefix, mirrored = _VGG[name]
    v = sio.read_vgg(folder, prefix=prefix, mirror_fix=mirror_fix)
    if v.points is None:
        raise ValueError("%s: no %sp3d file" % (name, prefix))
    if v.mirrored != (mirrored and mirror_fix):
        raise ValueError("%s: the mirrored world frame was %sdetected" % (
            name, "not " if mirrored and mirror_fix else ""))
    return Sequence(name, v.P, v.points, v.tracks.uv, v.tracks.seen, v.mirrored, True, True)


def _load_dinosaur(folder):
    P = sio.read_cameras(folder / "dino_Ps_from_mat_108x4.txt")
    tracks = sio.read_viff(folder / "viff.xy")
    if tracks.n_frames != P.shape[0]:
        raise ValueError("viff.xy: %d frames for %d cameras" % (tracks.n_frames, P.shape[0]))
    uv, seen = tracks.uv, tracks.seen
    X = triangulate_dlt(P, uv, seen)[:, :3]
    return Sequence("dinosaur", P, X, uv, seen, False, False, False)


_CACHE = {}


def load(name, mirror_fix=True):
    """The dataset `name` (folder name or alias) as a Sequence. Cached: treat the
    arrays as read-only (window() returns copies)."""
    name = canonical_name(name)
    key = (name, bool(mirror_fix))
    if key not in _CACHE:
        root = data_dir()
        if root is None or not (root / name).is_dir():
            raise FileNotFoundError("subsfm dataset %s not found (set SUBSFM_DATA)" % name)
        if name == "dinosaur":
            _CACHE[key] = _load_dinosaur(root / name)
        else:
            _CACHE[key] = _load_vgg(root / name, name, mirror_fix)
    return _CACHE[key]


def complete_windows(seq, nf, min_points=1):
    """[(start, count)] for every window of nf consecutive frames with at least
    min_points tracks complete in it, in order of start."""
    out = []
    for s in range(seq.n_frames - nf + 1):
        count = int(np.all(seq.seen[s:s + nf], axis=0).sum())
        if count >= min_points:
            out.append((s, count))
    return out


class Window:
    """nf consecutive frames start..start+nf-1 of a Sequence, np tracks complete in them.

    frames     (nf,) frame indices in the sequence;  points  (np,) track indices
    x          (nf,np,2) normalised coordinates, each frame with its own K: K_i^-1 (u, 1)
    R, T, Z    ground truth in the subsfm convention (module docstring), frame 0 =
               reference: R (nf,3,3) with R[0] = I, T (nf,3) with T[0] = 0, Z (np,) > 0;
               None for a non-metric sequence (dinosaur)
    tau        max_i |T^i| / min_p Z_p (None if not metric)
    u          (nf,np,2) pixel coordinates (the u[m][n][2] of the projective solvers)
    P          (nf,3,4) cameras;  X  (np,4) homogeneous points (X[:,3] = 1), so u ~ P X
    K          (nf,3,3) per-frame calibration
    """

    def __init__(self, seq, start, nf, points):
        f = np.arange(start, start + nf)
        self.name = seq.name
        self.frames = f
        self.points = points
        self.u = seq.uv[f][:, points].copy()
        self.P = seq.P[f].copy()
        self.K = seq.K[f].copy()
        self.X = np.hstack([seq.X[points], np.ones((len(points), 1))])
        uh = np.concatenate([self.u, np.ones(self.u.shape[:2] + (1,))], axis=2)
        xh = np.einsum("fij,fpj->fpi", np.linalg.inv(self.K), uh)
        self.x = xh[..., :2] / xh[..., 2:3]
        self.R = self.T = self.Z = self.tau = None
        if seq.metric:
            R0, t0, C0 = seq.R[start], seq.t[start], seq.C[start]
            self.R = np.einsum("fij,kj->fik", seq.R[f], R0)
            self.T = (seq.C[f] - C0) @ R0.T
            self.R[0] = np.eye(3)
            self.T[0] = 0.0
            X0 = seq.X[points] @ R0.T + t0
            self.Z = X0[:, 2].copy()
            self.tau = float(np.max(np.linalg.norm(self.T, axis=1)) / np.min(self.Z))

    @property
    def n_frames(self):
        return len(self.frames)

    @property
    def n_points(self):
        return len(self.points)

    def model_points(self):
        """Normalised coordinates (nf,np,2) that equation (1) predicts from the ground
        truth R, T, Z and the reference points x0 = projection of the GT points in frame 0
        (noise-free: they reproject exactly like P X through each K_i)."""
        x0 = np.linalg.solve(self.K[0], (self.X @ self.P[0].T).T).T
        x0 = x0 / x0[:, 2:3]
        Y = np.einsum("fij,fpj->fpi", self.R, x0[None] - self.T[:, None, :] / self.Z[None, :, None])
        return Y[..., :2] / Y[..., 2:3]

    def __repr__(self):
        return "Window(%s frames %d-%d, %d points%s)" % (
            self.name, self.frames[0], self.frames[-1], self.n_points,
            "" if self.tau is None else ", tau %.3f" % self.tau)


def window(seq, start, nf, min_points=1):
    """The Window of nf frames from `start` (seq: a Sequence or a dataset name) with
    every track complete in those frames. ValueError if fewer than min_points."""
    if isinstance(seq, str):
        seq = load(seq)
    if start < 0 or nf < 1 or start + nf > seq.n_frames:
        raise ValueError("frames %d..%d outside 0..%d" % (start, start + nf - 1, seq.n_frames - 1))
    points = np.flatnonzero(np.all(seq.seen[start:start + nf], axis=0))
    if seq.metric is False:
        points = points[np.all(np.isfinite(seq.X[points]), axis=1)]
    if len(points) < min_points:
        raise ValueError("%s frames %d..%d: %d complete tracks, need %d"
                         % (seq.name, start, start + nf - 1, len(points), min_points))
    return Window(seq, start, nf, points)


def summary_markdown():
    """A Markdown table of every dataset: counts, GT reprojection RMS (ours and INDEX.md),
    det P[:, :3] sign, the spread of the focal lengths, the best windows."""
    lines = ["| dataset | frames | tracks | obs | complete | GT RMS px (INDEX.md) | det P3 > 0 | fx range | most tracks in 3 / 5 frames (start) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name in NAMES:
        try:
            seq = load(name)
        except FileNotFoundError:
            lines.append("| %s | missing | | | | | | | |" % name)
            continue
        best = []
        for nf in (3, 5):
            w = complete_windows(seq, nf)
            if w:
                s, c = max(w, key=lambda sc: sc[1])
                best.append("%d (%d)" % (c, s))
            else:
                best.append("-")
        det_ok = all(np.linalg.det(p[:, :3]) > 0 for p in seq.P)
        fx = seq.K[:, 0, 0]
        lines.append("| %s | %d | %d | %d | %d | %.3f (%.3f) | %s | %.0f-%.0f | %s |" % (
            name, seq.n_frames, seq.n_points, int(seq.seen.sum()),
            int(np.all(seq.seen, axis=0).sum()), seq.reprojection_rms(), INDEX_RMS[name],
            "yes" if det_ok else "no", fx.min(), fx.max(), " / ".join(best)))
    return "\n".join(lines)


if __name__ == "__main__":
    if data_dir() is None:
        print("No dataset folder (../shared/data or $SUBSFM_DATA): nothing to summarise.")
    else:
        print("Real datasets in %s (house and corridor mirror-fixed; dinosaur points are "
              "our DLT triangulation, its cameras projective).\n" % data_dir())
        print(summary_markdown())
