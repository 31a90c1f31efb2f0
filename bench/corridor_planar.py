"""The planar methods on real data: the VGG corridor sequence (../shared/data/corridor, a
robot-like forward motion) in windows of 3 to 6 consecutive frames, every track complete in
the window, each frame normalised with its own K (RQ of its P) and the mirrored world frame
flipped (bench/datasets.py). Prints, per window, the rotation error, the translation error
(stacked T, scale-free), the mean per-frame translation-direction error and the depth error
against the ground truth, in degrees, for subsfm's automatic solve, hybrid (default and the
paper's iteration), multiple b, intersection and the linear-motion baseline, with OpenCV and
PoseLib (pairs (0, i), 1 px at the mean focal length) beside them.

    python bench/corridor_planar.py [--max-points N]

--max-points (default 120): windows with more complete tracks use an evenly spaced subset of
them, so that the O(np^3) intersection step stays fast (0: all tracks)."""
import argparse
import time

import numpy as np

import common
import datasets
import peers
import subsfm
from subsfm import small_baseline

METHODS = [("auto", dict()), ("hybrid", dict(method="hybrid")),
           ("hybrid paper", dict(method="hybrid", refit_steps=0)),
           ("multiple b", dict(method="multiple_b")), ("intersection", dict(method="intersection")),
           ("linear motion", dict(method="linear_motion", refit_steps=0))]


def errors(w, R, T, Z):
    m = common.motion_errors(w.R, w.T, w.Z, R, T, Z)
    return [m["rotation"], m["translation"], m["translation_per_frame"], m["depth"]]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--max-points", type=int, default=120)
    args = ap.parse_args()
    if datasets.data_dir() is None:
        print("(no ../shared/data: corridor skipped)")
        return
    seq = datasets.load("corridor")
    rows, summary = [], {}
    t_all = time.perf_counter()
    sizes = (3, 4) if common.quick() else (3, 4, 5, 6)
    for nf in sizes:
        for start, _ in datasets.complete_windows(seq, nf):
            w = datasets.window(seq, start, nf)
            keep = np.arange(w.n_points)
            if args.max_points and w.n_points > args.max_points:
                keep = np.linspace(0, w.n_points - 1, args.max_points).round().astype(int)
            x, Z = w.x[:, keep], w.Z[keep]
            label = "%d-%d (%d pts, tau %.2f)" % (start, start + nf - 1, len(keep), w.tau)

            class Sub:  # the window restricted to the kept points
                pass
            sub = Sub()
            sub.R, sub.T, sub.Z = w.R, w.T, Z
            for name, kw in METHODS:
                t0 = time.perf_counter()
                try:
                    r = small_baseline(x, **kw)
                    e = errors(sub, r.R, r.T, r.Z)
                    note = "%s/%s" % (r.motion, r.method)
                except subsfm.Error as exc:
                    e, note = [np.nan] * 4, "error %d" % exc.status
                ms = 1e3 * (time.perf_counter() - t0)
                rows.append([label, name] + e + [note, "%.1f" % ms])
                summary.setdefault(name, []).append(e)
            f = float(np.mean(w.K[:, 0, 0]))
            for pname, fn in peers.PEERS.items():
                res = fn(x, focal=f, threshold_px=1.0)
                rot, tr, failed = peers.direction_errors(w.R, w.T, res)
                rows.append([label, pname, rot, np.nan, tr, np.nan, "%d failed pairs" % failed,
                             "%.1f" % (1e3 * res.seconds)])
                summary.setdefault(pname, []).append([rot, np.nan, tr, np.nan])
    print("Corridor windows (frames, complete tracks used, tau = max |T| / min Z); errors in "
          "degrees against the ground truth; 'translation' is the stacked T (scale-free), "
          "'per-frame dir' the mean angle of each T^i; peers give no depth and pairwise "
          "scales.\n")
    print(common.markdown_table(["window", "method", "rotation", "translation", "per-frame dir",
                                 "depth", "motion/method used", "ms"], rows))
    print("\nMedians over the %d windows:\n" % len(summary["auto"]))
    srows = []
    for name, es in summary.items():
        e = np.asarray(es, dtype=float)
        srows.append([name] + [np.nanmedian(e[:, k]) if np.isfinite(e[:, k]).any() else "-"
                               for k in range(4)] + [int(np.sum(~np.isfinite(e[:, 0])))])
    print(common.markdown_table(["method", "rotation", "translation", "per-frame dir", "depth",
                                 "failed windows"], srows))
    print("\n(%.0f s)" % (time.perf_counter() - t_all))


if __name__ == "__main__":
    main()
