"""The command-line tool: `subsfm solve` (calibrated small-baseline windows)
and `subsfm projective` (uncalibrated), from track files to a one-screen
summary, poses (JSON, CSV) and points (PLY). `subsfm --help`; the formats:
docs/python.md. Exit status: 0 ok, 1 a window failed, 2 bad arguments or a bad
file (the message names the file and line)."""
from __future__ import annotations

import argparse
import pathlib
import sys
import time

import numpy

from . import io as sio
from ._lib import Error
from .eval import depth_error, rotation_error_mean, translation_error
from .projective import projective
from .refine import projective_sigma_hat
from .smallbase import small_baseline


class UsageError(Exception):
    """A bad argument: printed, exit status 2."""


def _frames(text):
    try:
        a, b = (int(v) for v in text.split("-")) if "-" in text else (int(text), int(text))
    except ValueError:
        raise UsageError("--frames %r: expected FIRST-LAST, e.g. 0-4" % text) from None
    if b < a:
        raise UsageError("--frames %s: the last frame precedes the first" % text)
    return a, b


def load_tracks(path):
    """Tracks from a track file (.txt, .csv, .npz), a VGG folder or a viff.xy."""
    p = pathlib.Path(path)
    if p.is_dir():
        return sio.read_vgg(p).tracks
    if p.name.endswith("viff.xy"):
        return sio.read_viff(p)
    return sio.read_tracks(p)


def windows(tracks, frames, length):
    """[(first, last)] frame-id windows: the --frames range (default: all
    frames), cut into consecutive windows of `length` frames if given."""
    a, b = frames if frames else (int(tracks.frames[0]), int(tracks.frames[-1]))
    if length is None:
        return [(a, b)]
    if length < 2 or length > b - a + 1:
        raise UsageError("--window %d: needs 2 <= N <= %d (the frames %d-%d)" % (length, b - a + 1,
                                                                              a, b))
    return [(s, s + length - 1) for s in range(a, b - length + 2)]


def _k_values(text):
    try:
        v = [float(t) for t in text.split(",")]
    except ValueError:
        raise UsageError("--K %r: expected fx,fy,cx,cy (pixels)" % text) from None
    if len(v) not in (4, 5):
        raise UsageError("--K %r: expected fx,fy,cx,cy or fx,fy,cx,cy,skew" % text)
    return sio.intrinsics(*v[:4], skew=v[4] if len(v) == 5 else 0.0)


def read_k_file(path):
    """{frame: K} from a file of 3 rows of 3 (one K for every frame, key None)
    or of lines "frame fx fy cx cy [skew]"."""
    rows = []
    for number, tokens in sio.tracks.commented_lines(path):
        try:
            rows.append((number, [float(t) for t in tokens]))
        except ValueError:
            raise sio.FormatError(path, number, "not a row of numbers: %r" % " ".join(tokens))
    if len(rows) == 3 and all(len(r) == 3 for _, r in rows):
        return {None: numpy.array([r for _, r in rows])}
    out = {}
    for number, r in rows:
        if len(r) not in (5, 6) or not float(r[0]).is_integer():
            raise sio.FormatError(path, number, "expected 'frame fx fy cx cy [skew]' or a 3 x 3 K")
        out[int(r[0])] = sio.intrinsics(*r[1:5], skew=r[5] if len(r) == 6 else 0.0)
    return out


class Calibration:
    """Per-frame K from --K, --K-file or --cameras."""

    def __init__(self, args):
        given = [a for a in ("K", "K_file", "cameras") if getattr(args, a)]
        if len(given) != 1:
            raise UsageError("solve needs exactly one of --K, --K-file, --cameras")
        if args.K:
            self.by_frame = {None: _k_values(args.K)}
        elif args.K_file:
            self.by_frame = read_k_file(args.K_file)
        else:
            ids, P = sio.read_camera_dir(args.cameras)
            K, _, _ = sio.decompose_cameras(P)
            self.by_frame = dict(zip(ids.tolist(), K))

    def window(self, first, last):
        if None in self.by_frame:
            return numpy.stack([self.by_frame[None]] * (last - first + 1))
        missing = [f for f in range(first, last + 1) if f not in self.by_frame]
        if missing:
            raise UsageError("no calibration for frame(s) %s" % missing)
        return numpy.stack([self.by_frame[f] for f in range(first, last + 1)])


class GroundTruth:
    """--compare-to DIR (*.P cameras, frame id in the name) and --points FILE."""

    def __init__(self, folder, points_file):
        self.ids, self.P = sio.read_camera_dir(folder)
        self.points = sio.read_points(points_file) if points_file else None

    def window(self, first, last, uv, track_ids):
        """(P (nf, 3, 4), points (np, 3) or None) of a window, mirror-fixed."""
        rows = [numpy.flatnonzero(self.ids == f) for f in range(first, last + 1)]
        if any(r.size == 0 for r in rows):
            raise UsageError("--compare-to: no camera for some of the frames %d-%d" % (first, last))
        P = self.P[[r[0] for r in rows]]
        points = None
        if self.points is not None:
            where = {t: k for k, t in enumerate(self.points[0].tolist())}
            if any(t not in where for t in track_ids.tolist()):
                raise UsageError("--points: some tracks of frames %d-%d have no point" % (first, last))
            points = self.points[1][[where[t] for t in track_ids.tolist()]]
        probe = points if points is not None else sio.dehomogenize(sio.triangulate(P, uv))
        P, fixed, mirrored = sio.unmirror(P, probe)
        return P, (fixed if points is not None else None)


def _summary_line(cells):
    return "| " + " | ".join(cells) + " |"


def _progress(k, n, first, last, t0):
    if n > 1:
        print("window %d/%d (frames %d-%d), %.1f s" % (k + 1, n, first, last,
                                                        time.perf_counter() - t0),
              file=sys.stderr, flush=True)


def _solve_window(args, tracks, calib, truth, first, last):
    uv, ids = tracks.window(first, last)
    K = calib.window(first, last)
    focal = float(numpy.mean(K[:, 0, 0]))
    label = ["%d-%d" % (first, last), "%d" % len(ids)]
    if len(ids) < 8:
        return label + ["-"] * 5 + ["too few complete tracks"], 1
    x = sio.normalize(uv, K)
    sigma = None if args.noise_px is None else args.noise_px / focal
    try:
        r = small_baseline(x, motion=args.motion, noise_sigma=sigma, refine=args.refine)
    except Error as exc:
        return label + ["-"] * 5 + ["error %d: %s" % (exc.status, exc.text)], 1
    row = label + [r.motion, "%d" % r.iterations, "%.3f" % (r.residual * focal)]
    if truth is not None:
        P, points = truth.window(first, last, uv, ids)
        _, R, t = sio.decompose_cameras(P)
        Rg, Tg, Zg = sio.to_window(R, t, points)
        row.append("%.4f / %s" % (rotation_error_mean(Rg, r.R), "-" if r.motion == "rotation"
                                  else "%.3f" % translation_error(Tg, r.T)))
        row.append("-" if Zg is None or r.motion == "rotation" else "%.2f" % depth_error(Zg, r.Z))
    else:
        row += ["-", "-"]
    row.append(["ok", "rotation only", "not converged"][r.status])
    if args.out:
        _write_solve(args.out, first, last, x, r, focal)
    return row, 0


def _write_solve(out, first, last, x, r, focal):
    out.mkdir(parents=True, exist_ok=True)
    stem = out / ("poses-%d-%d" % (first, last))
    frames = list(range(first, last + 1))
    info = {"motion": r.motion, "method": r.method, "iterations": r.iterations,
            "converged": r.converged, "residual_px": r.residual * focal, "status": r.status}
    sio.write_poses_json(stem.with_suffix(".json"), r.R, r.T, frames, extra=info)
    sio.write_poses_csv(stem.with_suffix(".csv"), r.R, r.T, frames)
    sio.write_ply(out / ("points-%d-%d.ply" % (first, last)), sio.points_frame0(x, r.Z),
                  comment="subsfm solve, frames %d-%d: points in frame-%d coordinates, mean "
                          "depth 1" % (first, last, first))


def cmd_solve(args):
    tracks = load_tracks(args.tracks)
    calib = Calibration(args)
    truth = GroundTruth(args.compare_to, args.points) if args.compare_to else None
    spans = windows(tracks, args.frames, args.window)
    print("subsfm solve %s: %r, motion %s" % (args.tracks, tracks, args.motion))
    print(_summary_line(["frames", "tracks", "motion", "iterations", "residual px",
                         "rotation / translation deg", "depth deg", "status"]))
    print(_summary_line(["---"] * 8))
    failed, t0 = 0, time.perf_counter()
    for k, (a, b) in enumerate(spans):
        _progress(k, len(spans), a, b, t0)
        row, bad = _solve_window(args, tracks, calib, truth, a, b)
        failed += bad
        print(_summary_line(row), flush=True)
    _footer(args, truth, len(spans), failed, t0)
    return 1 if failed else 0


def _footer(args, truth, n, failed, t0):
    print("%d window(s), %d failed, %.1f s%s%s" % (
        n, failed, time.perf_counter() - t0,
        "; errors against %s" % args.compare_to if truth is not None else "",
        "; written to %s" % args.out if args.out else ""))


def _projective_window(args, tracks, truth, first, last):
    uv, ids = tracks.window(first, last)
    label = ["%d-%d" % (first, last), "%d" % uv.shape[1]]
    try:
        p = projective(uv, refine=args.refine)
    except Error as exc:
        return label + ["-"] * 4 + ["error %d: %s" % (exc.status, exc.text)], 1
    row = label + ["%d" % p.iterations, "%.3f" % p.sigma_hat, "%.3g" % p.proximity]
    if truth is not None:
        row.append("%.3f" % provided_sigma_hat(truth.window(first, last, uv, ids)[0], uv))
    else:
        row.append("-")
    row.append("ok" if p.converged else "not converged")
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        frames = list(range(first, last + 1))
        sio.write_cameras_json(args.out / ("cameras-%d-%d.json" % (first, last)), p.P, frames,
                               extra={"sigma_hat_px": p.sigma_hat, "iterations": p.iterations})
        sio.write_ply(args.out / ("points-%d-%d.ply" % (first, last)), sio.dehomogenize(p.X),
                      comment="subsfm projective, frames %d-%d: a projective reconstruction"
                              % (first, last))
    return row, 0


def provided_sigma_hat(P, uv):
    """sigma-hat (paper 001, (41)) of given cameras on a window's tracks, the
    points triangulated (DLT) from the window's own views: like for like with
    the factorization."""
    return projective_sigma_hat(uv, P, sio.triangulate(P, uv))


def cmd_projective(args):
    tracks = load_tracks(args.tracks)
    truth = GroundTruth(args.compare_to, None) if args.compare_to else None
    spans = windows(tracks, args.frames, args.window)
    print("subsfm projective %s: %r" % (args.tracks, tracks))
    print(_summary_line(["frames", "tracks", "iterations", "sigma-hat px", "proximity",
                         "provided cameras' sigma-hat px", "status"]))
    print(_summary_line(["---"] * 7))
    failed, t0 = 0, time.perf_counter()
    for k, (a, b) in enumerate(spans):
        _progress(k, len(spans), a, b, t0)
        row, bad = _projective_window(args, tracks, truth, a, b)
        failed += bad
        print(_summary_line(row), flush=True)
    _footer(args, truth, len(spans), failed, t0)
    return 1 if failed else 0


def parser():
    ap = argparse.ArgumentParser(prog="subsfm", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("tracks", help="track file (.txt frame track u v, .csv, .npz), a VGG "
                                       "folder or a viff.xy")
    common.add_argument("--frames", type=_frames, help="FIRST-LAST frame ids (default: all)")
    common.add_argument("--window", type=int, help="solve every window of N consecutive frames")
    common.add_argument("--refine", action="store_true", help="then minimise the re-projection "
                                                              "error")
    common.add_argument("--out", type=pathlib.Path, help="folder for poses and points")
    common.add_argument("--compare-to", help="folder of ground-truth cameras (*.P)")
    s = sub.add_parser("solve", parents=[common], help="calibrated small-baseline SfM")
    s.add_argument("--K", help="fx,fy,cx,cy[,skew] pixels, every frame")
    s.add_argument("--K-file", help="3 x 3 K, or lines 'frame fx fy cx cy [skew]'")
    s.add_argument("--cameras", help="folder of *.P cameras: K of each frame by RQ")
    s.add_argument("--motion", default="auto", choices=["auto", "general", "planar", "linear"])
    s.add_argument("--noise-px", type=float, help="tracker noise per coordinate, pixels")
    s.add_argument("--points", help="ground-truth points 'track X Y Z' (depth error)")
    s.set_defaults(run=cmd_solve)
    p = sub.add_parser("projective", parents=[common], help="uncalibrated projective SfM")
    p.set_defaults(run=cmd_projective)
    return ap


def main(argv=None):
    args = parser().parse_args(argv)
    try:
        return args.run(args)
    except (sio.FormatError, UsageError, OSError) as exc:
        print("subsfm: error: %s" % exc, file=sys.stderr)
        return 2
    except ValueError as exc:   # a frame range or array the data cannot give
        print("subsfm: error: %s" % exc, file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
