"""Readers for the Oxford VGG multi-view data layout (the corridor, model
house, Merton, library and Wadham sets; the dinosaur's viff.xy):

    PREFIXnnn.P          3 x 4 camera matrix of frame nnn (pixels)
    PREFIXnnn.corners    one corner "x y" per line (pixels)
    PREFIXnview-corners  one row per 3-D point, one column per frame: the
                         0-based corner index in that frame, * if not seen
    PREFIXp3d            one 3-D point "X Y Z" per row of nview-corners
    viff.xy              one row per track: x1 y1 x2 y2 ... (-1 -1 if not seen)

Some sets (corridor, model house) have a mirrored world frame: det P[:, :3] < 0
for every camera while every point has P_3 . X > 0. read_vgg() detects this
and applies X -> diag(1, 1, -1) X, P -> P diag(1, 1, -1, 1), which leaves every
projection unchanged and makes the cameras right-handed (`.mirrored` says so)."""
from __future__ import annotations

import pathlib
import re
from typing import Optional

import numpy

from .tracks import FormatError, Tracks, _float, _int, commented_lines

MIRROR3 = numpy.diag([1.0, 1.0, -1.0])
MIRROR4 = numpy.diag([1.0, 1.0, -1.0, 1.0])


def _token_lines(path):
    """(line number, tokens) of every non-blank line of a whitespace-separated file."""
    with open(path) as f:
        for number, raw in enumerate(f, 1):
            tokens = raw.split()
            if tokens:
                yield number, tokens


def _numeric_rows(path, columns, what):
    """The rows of a whitespace-separated numeric file, each of `columns` floats."""
    rows = []
    for number, tokens in _token_lines(path):
        if len(tokens) != columns:
            raise FormatError(path, number, "%d columns, expected %d (%s)"
                              % (len(tokens), columns, what))
        rows.append([_float(t, what, path, number) for t in tokens])
    return numpy.array(rows, dtype=float).reshape(-1, columns)


def read_P(path) -> numpy.ndarray:
    """A 3 x 4 camera matrix (three rows of four numbers)."""
    P = _numeric_rows(path, 4, "a row of P")
    if P.shape != (3, 4):
        raise FormatError(path, None, "%d rows, expected 3 (a 3 x 4 camera matrix)" % len(P))
    return P


def read_cameras(source) -> numpy.ndarray:
    """Camera matrices (m, 3, 4): from a folder (every *.P file, in name order),
    a list of P files, or one text file of 3m rows of 4 numbers (e.g. the
    dinosaur's 108 x 4 file)."""
    source = [source] if isinstance(source, (str, pathlib.Path)) else list(source)
    if len(source) == 1 and pathlib.Path(source[0]).is_dir():
        files = sorted(pathlib.Path(source[0]).glob("*.P"))
        if not files:
            raise FormatError(source[0], None, "no *.P camera files in this folder")
        return numpy.stack([read_P(f) for f in files])
    if len(source) == 1 and not str(source[0]).endswith(".P"):
        rows = _numeric_rows(source[0], 4, "a row of P")
        if len(rows) % 3:
            raise FormatError(source[0], None, "%d rows: not a stack of 3 x 4 matrices" % len(rows))
        return rows.reshape(-1, 3, 4)
    return numpy.stack([read_P(f) for f in source])


def read_camera_dir(folder):
    """(frame ids (m,), P (m, 3, 4)) of every *.P file in a folder, the frame id
    being the last number in the file name (bt.003.P -> 3), in id order."""
    folder = pathlib.Path(folder)
    files = list(folder.glob("*.P"))
    if not files:
        raise FormatError(folder, None, "no *.P camera files in this folder")
    ids = []
    for f in files:
        digits = re.findall(r"[0-9]+", f.stem)
        if not digits:
            raise FormatError(f, None, "no frame number in the file name (e.g. cam.003.P)")
        ids.append(int(digits[-1]))
    if len(set(ids)) != len(ids):
        raise FormatError(folder, None, "two camera files with one frame number")
    order = numpy.argsort(ids)
    return numpy.array(ids)[order], numpy.stack([read_P(files[k]) for k in order])


def read_points(path):
    """(track ids (n,), points (n, 3)) of a "track X Y Z" text file (# comments)."""
    ids, pts = [], []
    for number, tokens in commented_lines(path, 4, "track X Y Z"):
        ids.append(_int(tokens[0], "track", path, number))
        pts.append([_float(t, "coordinate", path, number) for t in tokens[1:]])
    return numpy.array(ids, dtype=numpy.int64), numpy.array(pts, dtype=float).reshape(-1, 3)


def read_corners(path) -> numpy.ndarray:
    """Corners (n, 2), one "x y" per line."""
    return _numeric_rows(path, 2, "corner x y")


def read_nview(path, n_frames: Optional[int] = None) -> numpy.ndarray:
    """An nview file as int indices (ntracks, nframes), -1 where it has *."""
    rows = []
    for number, tokens in _token_lines(path):
        if n_frames is None:
            n_frames = len(tokens)
        if len(tokens) != n_frames:
            raise FormatError(path, number, "%d columns, expected %d (one per frame)"
                              % (len(tokens), n_frames))
        row = []
        for t in tokens:
            k = -1 if t == "*" else _int(t, "corner index", path, number)
            if t != "*" and k < 0:
                raise FormatError(path, number, "corner index %d is negative (* marks a "
                                  "missing entry)" % k)
            row.append(k)
        rows.append(row)
    if not rows:
        raise FormatError(path, None, "no rows")
    return numpy.array(rows, dtype=numpy.int64)


class VGGSequence:
    """A VGG data folder: tracks (Tracks, frame ids 0..m-1, track id = row of
    nview-corners), P (m, 3, 4) cameras, points (ntracks, 3) or None, and
    mirrored (the mirror fix of the module docstring was applied)."""

    def __init__(self, tracks, P, points, mirrored):
        self.tracks = tracks
        self.P = P
        self.points = points
        self.mirrored = mirrored

    def __repr__(self):
        return "VGGSequence(%r%s)" % (self.tracks, ", mirror-fixed" if self.mirrored else "")


def _prefix(folder):
    hits = sorted(folder.glob("*nview-corners"))
    if not hits:
        raise FormatError(folder, None, "no *nview-corners file: not a VGG data folder")
    return hits[0].name[:-len("nview-corners")]


def read_vgg(folder, prefix: Optional[str] = None, mirror_fix: bool = True) -> VGGSequence:
    """Tracks, cameras and points of a VGG folder (module docstring). prefix:
    what precedes the frame number ("bt." for bt.000.P); found from the
    nview-corners file if None."""
    folder = pathlib.Path(folder)
    prefix = _prefix(folder) if prefix is None else prefix
    pfiles = sorted(f for f in folder.glob(prefix + "*.P")
                    if re.fullmatch(re.escape(prefix) + r"[0-9]+\.P", f.name))
    if not pfiles:
        raise FormatError(folder, None, "no %sNNN.P camera files" % prefix)
    P = numpy.stack([read_P(f) for f in pfiles])
    nview = folder / (prefix + "nview-corners")
    idx = read_nview(nview, len(pfiles))
    m, n = len(pfiles), len(idx)
    uv = numpy.full((m, n, 2), numpy.nan)
    for i, pf in enumerate(pfiles):
        cfile = pf.with_suffix(".corners")
        corners = read_corners(cfile)
        col = idx[:, i]
        bad = numpy.flatnonzero(col >= len(corners))
        if bad.size:
            raise FormatError(nview, _data_line(nview, bad[0]),
                              "frame %d: corner index %d out of range (%s has %d corners)"
                              % (i, col[bad[0]], cfile.name, len(corners)))
        uv[i, col >= 0] = corners[col[col >= 0]]
    seen = (idx >= 0).T.copy()
    points = None
    p3d = folder / (prefix + "p3d")
    if p3d.exists():
        points = _numeric_rows(p3d, 3, "point X Y Z")
        if len(points) != n:
            raise FormatError(p3d, None, "%d points for %d rows of %s" % (len(points), n,
                                                                          nview.name))
    mirrored = False
    if mirror_fix:
        P, points, mirrored = unmirror(P, points, seen)
    tracks = Tracks(numpy.arange(m), numpy.arange(n), uv, seen, str(folder))
    return VGGSequence(tracks, P, points, mirrored)


def _data_line(path, row):
    """1-based line number of the row-th non-blank line of a file."""
    for k, (number, _) in enumerate(_token_lines(path)):
        if k == row:
            return number
    return None


def _is_mirrored(P, points, seen=None):
    """det P[:, :3] < 0 for every camera while the points it sees (seen
    (m, n), None: all) are in front (P_3 . X > 0): a left-handed world frame."""
    if not all(numpy.linalg.det(p[:, :3]) < 0 for p in P):
        return False
    Xh = numpy.hstack([points, numpy.ones((len(points), 1))])
    w = numpy.einsum("mk,nk->mn", P[:, 2, :], Xh)
    return bool(numpy.all(w[seen] > 0 if seen is not None else w > 0))


def unmirror(P, points=None, seen=None):
    """(P, points, mirrored): the mirror fix of the module docstring applied
    when P and the points show a mirrored world frame; else unchanged."""
    if points is None or not _is_mirrored(P, points, seen):
        return P, points, False
    return P @ MIRROR4, points @ MIRROR3, True


def read_viff(path) -> Tracks:
    """The dinosaur's viff.xy: one row per track, x y per frame, -1 -1 where
    the track is not seen. Frame ids are 0-based column pairs (the file's
    frame 1 is frame 0)."""
    rows = []
    for number, tokens in _token_lines(path):
        if len(tokens) % 2 or (rows and len(tokens) != len(rows[0])):
            raise FormatError(path, number, "%d columns, expected %s (x y per frame)"
                              % (len(tokens), len(rows[0]) if rows else "an even count"))
        rows.append([_float(t, "coordinate", path, number) for t in tokens])
    if not rows:
        raise FormatError(path, None, "no rows")
    xy = numpy.array(rows)
    n, m = xy.shape[0], xy.shape[1] // 2
    uv = xy.reshape(n, m, 2).transpose(1, 0, 2).copy()
    seen = ~numpy.all(uv == -1.0, axis=2)
    uv[~seen] = numpy.nan
    return Tracks(numpy.arange(m), numpy.arange(n), uv, seen, str(path))
