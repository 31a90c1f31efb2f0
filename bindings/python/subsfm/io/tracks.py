"""Point tracks and their file formats. A Tracks object holds observations
frame-major as the solvers want them, with missing entries marked in a mask;
readers never guess: a bad token is a FormatError naming the file and line.

The plain-text track format (read_tracks, write_tracks), one observation per
line:

    # comment (anywhere; also after data on a line)
    frame track u v

frame and track are integer ids (any order, any gaps), u and v finite floats
(pixels, or normalised coordinates); a missing observation is simply absent,
and each (frame, track) pair appears at most once. CSV (.csv): the same four
columns named in a header line (other columns ignored). NumPy (.npz): 1-d
arrays `frame`, `track`, `u`, `v` of one length."""
from __future__ import annotations

import csv
import pathlib
from typing import Optional, Tuple

import numpy


class FormatError(ValueError):
    """A file that does not hold what its format says: `.path`, `.line` (1-based,
    None for the whole file) and the message, shown as "path:line: message"."""

    def __init__(self, path, line, message):
        self.path = str(path)
        self.line = line
        self.reason = message
        where = self.path if line is None else "%s:%d" % (self.path, line)
        super().__init__("%s: %s" % (where, message))


class Tracks:
    """Observations of ntracks points over nframes frames.

    frames (nframes,) int   frame ids, increasing
    ids    (ntracks,) int   track ids, increasing
    uv     (nframes, ntracks, 2) float   coordinates, NaN where not observed
    seen   (nframes, ntracks) bool       the visibility mask"""

    def __init__(self, frames, ids, uv, seen, source=""):
        self.frames = numpy.asarray(frames, dtype=numpy.int64)
        self.ids = numpy.asarray(ids, dtype=numpy.int64)
        self.uv = numpy.asarray(uv, dtype=numpy.float64)
        self.seen = numpy.asarray(seen, dtype=bool)
        self.source = str(source)

    @property
    def n_frames(self) -> int:
        return len(self.frames)

    @property
    def n_tracks(self) -> int:
        return len(self.ids)

    def frame_index(self, frame: int) -> int:
        """Position of the frame id `frame` in self.frames; ValueError if absent."""
        hit = numpy.flatnonzero(self.frames == frame)
        if not hit.size:
            raise ValueError("%s: no frame %d (frames %s)" % (self.source or "tracks", frame,
                                                               _ranges(self.frames)))
        return int(hit[0])

    def window(self, first: int, last: int) -> Tuple[numpy.ndarray, numpy.ndarray]:
        """The tracks complete in the frames first..last (frame ids, inclusive,
        every id in between present): (uv (nf, np, 2), track ids (np,))."""
        a, b = self.frame_index(first), self.frame_index(last)
        if b < a:
            raise ValueError("frames %d-%d: the last frame precedes the first" % (first, last))
        if b - a != last - first:
            raise ValueError("frames %d-%d: frames missing in between (have %s)"
                             % (first, last, _ranges(self.frames)))
        keep = numpy.all(self.seen[a:b + 1], axis=0)
        return self.uv[a:b + 1][:, keep].copy(), self.ids[keep].copy()

    def __repr__(self):
        return "Tracks(%d frames %s, %d tracks, %d observations%s)" % (
            self.n_frames, _ranges(self.frames), self.n_tracks, int(self.seen.sum()),
            ", " + self.source if self.source else "")


def _ranges(ids):
    ids = list(ids)
    if not ids:
        return "none"
    return "%d-%d" % (ids[0], ids[-1]) if ids == list(range(ids[0], ids[-1] + 1)) else str(ids)


def tracks_from_observations(frame, track, u, v, source="", lines=None) -> Tracks:
    """Tracks from parallel 1-d sequences of observations. lines: the source
    line of each observation, for the message about a pair given twice."""
    frame = numpy.asarray(frame, dtype=numpy.int64)
    track = numpy.asarray(track, dtype=numpy.int64)
    frames, fi = numpy.unique(frame, return_inverse=True)
    ids, ti = numpy.unique(track, return_inverse=True)
    key = fi * len(ids) + ti
    order = numpy.argsort(key, kind="stable")
    dup = numpy.flatnonzero(numpy.diff(key[order]) == 0)
    if dup.size:
        k1, k2 = order[dup[0]], order[dup[0] + 1]
        where = (lines[k2] if lines is not None else None)
        first = ("line %d" % lines[k1]) if lines is not None else "observation %d" % k1
        raise FormatError(source, where, "frame %d track %d observed twice (first on %s)"
                          % (frame[k2], track[k2], first))
    uv = numpy.full((len(frames), len(ids), 2), numpy.nan)
    seen = numpy.zeros((len(frames), len(ids)), dtype=bool)
    uv[fi, ti, 0] = u
    uv[fi, ti, 1] = v
    seen[fi, ti] = True
    return Tracks(frames, ids, uv, seen, source)


def _int(token, what, path, line):
    try:
        return int(token)
    except ValueError:
        raise FormatError(path, line, "%s %r is not an integer" % (what, token)) from None


def _float(token, what, path, line):
    try:
        value = float(token)
    except ValueError:
        raise FormatError(path, line, "%s %r is not a number" % (what, token)) from None
    if not numpy.isfinite(value):
        raise FormatError(path, line, "%s %r is not finite (leave a missing observation out)"
                          % (what, token))
    return value


def commented_lines(path, columns=None, what=""):
    """(line number, tokens) of every line of a text file with # comments
    removed and blank lines skipped; with `columns`, a line of another count
    is a FormatError ("3 columns, expected 4 (what)")."""
    with open(path) as f:
        for number, raw in enumerate(f, 1):
            tokens = raw.split("#", 1)[0].split()
            if not tokens:
                continue
            if columns is not None and len(tokens) != columns:
                raise FormatError(path, number, "%d columns, expected %d (%s)"
                                  % (len(tokens), columns, what))
            yield number, tokens


def read_tracks_text(path) -> Tracks:
    """The plain-text track format (module docstring)."""
    rows, lines = [], []
    for number, tokens in commented_lines(path, 4, "frame track u v"):
        rows.append((_int(tokens[0], "frame", path, number),
                     _int(tokens[1], "track", path, number),
                     _float(tokens[2], "u", path, number),
                     _float(tokens[3], "v", path, number)))
        lines.append(number)
    return _from_rows(rows, lines, path)


def _from_rows(rows, lines, path):
    if not rows:
        raise FormatError(path, None, "no observations")
    f, t, u, v = zip(*rows)
    return tracks_from_observations(f, t, u, v, str(path), lines)


def read_tracks_csv(path) -> Tracks:
    """CSV with a header line naming the columns frame, track, u, v (any
    order; other columns ignored; lines starting with # skipped)."""
    with open(path, newline="") as f:
        numbered = [(n, line) for n, line in enumerate(f, 1) if line.strip()
                    and not line.lstrip().startswith("#")]
    if not numbered:
        raise FormatError(path, None, "no header line")
    reader = csv.reader([line for _, line in numbered])
    header = [h.strip().lower() for h in next(reader)]
    missing = [c for c in ("frame", "track", "u", "v") if c not in header]
    if missing:
        raise FormatError(path, numbered[0][0], "the header lacks column(s) %s (need frame, "
                          "track, u, v)" % ", ".join(missing))
    col = [header.index(c) for c in ("frame", "track", "u", "v")]
    rows, lines = [], []
    for (number, _), row in zip(numbered[1:], reader):
        if len(row) != len(header):
            raise FormatError(path, number, "%d columns, the header has %d" % (len(row), len(header)))
        rows.append((_int(row[col[0]].strip(), "frame", path, number),
                     _int(row[col[1]].strip(), "track", path, number),
                     _float(row[col[2]].strip(), "u", path, number),
                     _float(row[col[3]].strip(), "v", path, number)))
        lines.append(number)
    return _from_rows(rows, lines, path)


def read_tracks_npz(path) -> Tracks:
    """.npz with 1-d arrays frame, track, u, v of one length."""
    with numpy.load(path) as data:
        missing = [k for k in ("frame", "track", "u", "v") if k not in data]
        if missing:
            raise FormatError(path, None, "no array(s) %s (need frame, track, u, v)"
                              % ", ".join(missing))
        arrays = [numpy.asarray(data[k]) for k in ("frame", "track", "u", "v")]
    if any(a.ndim != 1 or len(a) != len(arrays[0]) for a in arrays):
        raise FormatError(path, None, "frame, track, u, v must be 1-d arrays of one length, got "
                          "shapes %s" % [a.shape for a in arrays])
    if arrays[0].dtype.kind not in "iu" or arrays[1].dtype.kind not in "iu":
        raise FormatError(path, None, "frame and track must be integer arrays")
    bad = ~(numpy.isfinite(arrays[2]) & numpy.isfinite(arrays[3]))
    if bad.any():
        raise FormatError(path, None, "u or v not finite at index %d (leave missing "
                          "observations out)" % numpy.flatnonzero(bad)[0])
    return tracks_from_observations(*arrays, source=str(path))


def read_tracks(path) -> Tracks:
    """A track file by its suffix: .csv, .npz, otherwise the plain-text format."""
    suffix = pathlib.Path(path).suffix.lower()
    if suffix == ".csv":
        return read_tracks_csv(path)
    if suffix == ".npz":
        return read_tracks_npz(path)
    return read_tracks_text(path)


def write_tracks(path, tracks: Tracks, comment: Optional[str] = None, digits: int = 6) -> None:
    """The plain-text track format; `comment` lines go first as # comments."""
    with open(path, "w") as f:
        f.write("# subsfm tracks: frame track u v (missing observations absent)\n")
        for line in (comment or "").splitlines():
            f.write("# %s\n" % line)
        for i, frame in enumerate(tracks.frames):
            for j in numpy.flatnonzero(tracks.seen[i]):
                f.write("%d %d %.*g %.*g\n" % (frame, tracks.ids[j], digits, tracks.uv[i, j, 0],
                                               digits, tracks.uv[i, j, 1]))
