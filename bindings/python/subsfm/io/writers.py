"""Writers of results: poses (JSON, CSV) with their convention stated in the
file, points (PLY, readable by MeshLab and Open3D), and the JSON reader of the
poses for checks."""
from __future__ import annotations

import json
from typing import Optional, Sequence

import numpy
from numpy.typing import ArrayLike

CALIBRATED = ("subsfm window convention (paper 000, equation (1)): frame 0 of the window is the "
              "reference; a point with frame-0 coordinates X0 has frame-i coordinates "
              "R (X0 - T); R[0] = I, T[0] = 0; T is the centre of camera i in frame-0 "
              "coordinates, in the units of the depths (mean depth 1 unless stated)")
PROJECTIVE = ("projective cameras P (3 x 4, pixels): lambda (u, v, 1) = P X for the homogeneous "
              "points X of the same reconstruction (defined up to a 4 x 4 homography)")


def write_poses_json(path, R: ArrayLike, T: ArrayLike, frames: Optional[Sequence[int]] = None,
                     convention: str = CALIBRATED, extra: Optional[dict] = None) -> None:
    """Poses R (nf, 3, 3), T (nf, 3) of the frames `frames` (ids, default
    0..nf-1) as JSON {"convention", "frames": [{"frame", "R", "T"}], ...extra}."""
    R = numpy.asarray(R, float)
    T = numpy.asarray(T, float)
    frames = range(len(R)) if frames is None else frames
    doc = {"convention": convention,
           "frames": [{"frame": int(f), "R": R[k].tolist(), "T": T[k].tolist()}
                      for k, f in enumerate(frames)]}
    doc.update(extra or {})
    with open(path, "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")


def read_poses_json(path):
    """(frames (nf,), R (nf, 3, 3), T (nf, 3), the whole document) of write_poses_json."""
    with open(path) as f:
        doc = json.load(f)
    frames = numpy.array([e["frame"] for e in doc["frames"]])
    R = numpy.array([e["R"] for e in doc["frames"]], dtype=float)
    T = numpy.array([e["T"] for e in doc["frames"]], dtype=float)
    return frames, R, T, doc


def write_poses_csv(path, R: ArrayLike, T: ArrayLike, frames: Optional[Sequence[int]] = None,
                    convention: str = CALIBRATED) -> None:
    """One line per frame: frame, r11..r33 (row-major), t1, t2, t3, after #
    comment lines stating the convention."""
    R = numpy.asarray(R, float)
    T = numpy.asarray(T, float)
    frames = range(len(R)) if frames is None else frames
    with open(path, "w") as f:
        f.write("# %s\n" % convention)
        f.write("frame," + ",".join("r%d%d" % (i, j) for i in (1, 2, 3) for j in (1, 2, 3))
                + ",t1,t2,t3\n")
        for k, fr in enumerate(frames):
            f.write("%d,%s\n" % (fr, ",".join("%.17g" % v for v in
                                             list(R[k].ravel()) + list(T[k]))))


def write_cameras_json(path, P: ArrayLike, frames: Optional[Sequence[int]] = None,
                       extra: Optional[dict] = None) -> None:
    """Projective cameras P (m, 3, 4) as JSON {"convention", "frames": [{"frame", "P"}]}."""
    P = numpy.asarray(P, float)
    frames = range(len(P)) if frames is None else frames
    doc = {"convention": PROJECTIVE,
           "frames": [{"frame": int(f), "P": P[k].tolist()} for k, f in enumerate(frames)]}
    doc.update(extra or {})
    with open(path, "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")


def write_ply(path, points: ArrayLike, comment: str = "") -> None:
    """ASCII PLY of points (n, 3) (non-finite rows are left out)."""
    X = numpy.asarray(points, float).reshape(-1, 3)
    X = X[numpy.all(numpy.isfinite(X), axis=1)]
    with open(path, "w") as f:
        f.write("ply\nformat ascii 1.0\n")
        for line in comment.splitlines():
            f.write("comment %s\n" % line)
        f.write("element vertex %d\nproperty double x\nproperty double y\nproperty double z\n"
                "end_header\n" % len(X))
        for p in X:
            f.write("%.9g %.9g %.9g\n" % tuple(p))
