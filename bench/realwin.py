"""The default solve on real windows (issue 11): every consecutive window of 3 to 6 frames of
the VGG corridor and model house (../shared/data), the tracks complete in the window (all of
them), each frame normalised with its own K (bench/datasets.py), judged against the
re-projection optimum started at the provided cameras (bench/optimal.py: bundle adjustment
over R, T and the points with K fixed, frame 0 held).

    python bench/realwin.py [--rows] [--only corridor|model_house]

Errors in degrees against the provided cameras: the mean rotation error over frames 1.. and
the mean per-frame translation-direction error (the one measure the pairwise peers give as
well). A window counts as "within" when the rotation error is at most max(2x the optimum's,
0.1 deg) and the translation error at most max(2x the optimum's, 0.5 deg), and as "at the
optimum" when both are within 1.05x the optimum's (+1e-6 deg). Solvers: subsfm's default
solve (small_baseline(x)), the default followed by the Python-side refinement
(refine=True), PoseLib (5-point LO-RANSAC + refinement) and OpenCV (5-point RANSAC) per pair
(0, i) at 1 px and the mean focal length of the window. An error status counts as a miss.
Time: wall per window (one core, OPENBLAS_NUM_THREADS=1 from bench/run.sh), the median over
the windows, and subsfm's median beside PoseLib's.

--rows prints the per-window table as well.
"""
import argparse
import time

import numpy as np

import common
import datasets
import optimal
import peers
import subsfm
from subsfm import small_baseline

SEQUENCES = ("corridor", "model_house")
FRAMES = (3, 4, 5, 6)
ROT_FLOOR, TR_FLOOR, FACTOR, AT_OPT = 0.1, 0.5, 2.0, 1.05


def windows(only=None):
    """Yield (label, window) for every window of the issue: 56 in all."""
    for name in SEQUENCES:
        if only and name != only:
            continue
        seq = datasets.load(name)
        for nf in FRAMES:
            for start, _ in datasets.complete_windows(seq, nf, min_points=8):
                w = datasets.window(seq, start, nf)
                yield "%s %d-%d (%d pts, tau %.2f)" % (name, start, start + nf - 1,
                                                       w.n_points, w.tau), w


def optimum(w):
    X0 = w.Z[:, None] * np.hstack([w.model_points()[0], np.ones((w.n_points, 1))])
    res = optimal.optimal_calibrated(w.x, w.R, w.T, w.Z, X=X0)
    return errors(w, res.R, res.T)


def errors(w, R, T):
    m = common.motion_errors(w.R, w.T, w.Z, R, T)
    return m["rotation"], m["translation_per_frame"]


def judge(e, opt):
    """(within, at_optimum) for errors e = (rot, tr) against the optimum's."""
    rot, tr = e
    if not (np.isfinite(rot) and np.isfinite(tr)):
        return False, False
    within = rot <= max(FACTOR * opt[0], ROT_FLOOR) and tr <= max(FACTOR * opt[1], TR_FLOOR)
    at = rot <= AT_OPT * opt[0] + 1e-6 and tr <= AT_OPT * opt[1] + 1e-6
    return within, at


def subsfm_solver(**kw):
    def run(w):
        t0 = time.perf_counter()
        try:
            r = small_baseline(w.x, **kw)
        except subsfm.Error as exc:
            return (np.nan, np.nan), "error %d" % exc.status, time.perf_counter() - t0
        secs = time.perf_counter() - t0
        note = "%s/%s st %d" % (r.motion, r.method, r.status)
        if r.status != 0:   # a qualified status: an honest miss, never an OK
            note += " (qualified)"
        return errors(w, r.R, r.T), note, secs
    return run


def peer_solver(fn):
    def run(w):
        f = float(np.mean(w.K[:, 0, 0]))
        res = fn(w.x, focal=f, threshold_px=1.0)
        rot, tr, failed = peers.direction_errors(w.R, w.T, res)
        if failed:
            rot, tr = np.nan, np.nan
        return (rot, tr), "%d failed pairs" % failed, res.seconds
    return run


SOLVERS = [("subsfm default", subsfm_solver()),
           ("subsfm default + refine=True", subsfm_solver(refine=True)),
           ("subsfm robust off", subsfm_solver(robust=False)),
           ("PoseLib per pair", peer_solver(peers.poselib_relative_poses)),
           ("OpenCV per pair", peer_solver(peers.opencv_relative_poses))]


def error_table(solvers, tally, opt_errors):
    """Each solver's errors against the provided cameras over every window
    (a failed window counts as missing), beside the optimum's, and on how many
    windows it is closer to / further from the provided cameras than the
    optimum by more than the at-optimum margin (1.05x): "at optimum" says only
    whether an answer is the optimum, not whether it is worse."""
    opt = np.array(opt_errors, dtype=float)
    rows = [["optimum (reference)", "%.4f" % np.median(opt[:, 0]), "%.4f" % np.mean(opt[:, 0]),
             "%.3f" % np.median(opt[:, 1]), "%.3f" % np.mean(opt[:, 1]), "-", "-", "0"]]
    for name, _ in solvers:
        e = np.array(tally[name][4], dtype=float)
        ok = np.all(np.isfinite(e), axis=1)
        better = ok[:, None] & (AT_OPT * e < opt)
        worse = ok[:, None] & (e > AT_OPT * opt)
        rows.append([name, "%.4f" % np.median(e[ok, 0]), "%.4f" % np.mean(e[ok, 0]),
                     "%.3f" % np.median(e[ok, 1]), "%.3f" % np.mean(e[ok, 1]),
                     "%d / %d" % (np.sum(better[:, 0]), np.sum(worse[:, 0])),
                     "%d / %d" % (np.sum(better[:, 1]), np.sum(worse[:, 1])),
                     "%d" % np.sum(~ok)])
    return common.markdown_table(["solver", "rotation median", "rotation mean",
                                  "translation median", "translation mean",
                                  "rotation closer / further (> 5%)",
                                  "translation closer / further (> 5%)", "no answer"], rows)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rows", action="store_true")
    ap.add_argument("--only", choices=SEQUENCES)
    ap.add_argument("--solvers", default="", help="comma-separated prefixes of solver names "
                    "(default: all), e.g. 'subsfm default,PoseLib'")
    args = ap.parse_args()
    solvers = [(n, f) for n, f in SOLVERS
               if not args.solvers or any(n == s or (s != "subsfm default" and n.startswith(s))
                                          for s in args.solvers.split(","))]
    if datasets.data_dir() is None:
        print("(no ../shared/data: real windows skipped)")
        return
    t_all = time.perf_counter()
    rows, tally = [], {name: [0, 0, [], [], []] for name, _ in solvers}
    opt_errors = []
    count = 0
    for label, w in windows(args.only):
        count += 1
        opt = optimum(w)
        opt_errors.append(opt)
        rows.append([label, "optimum", opt[0], opt[1], "", "", ""])
        for name, run in solvers:
            e, note, secs = run(w)
            within, at = judge(e, opt)
            t = tally[name]
            t[0] += within
            t[1] += at
            t[2].append(secs)
            t[4].append(e)
            if not within:
                t[3].append(label.split(" (")[0])
            rows.append([label, name, e[0], e[1], "yes" if within else "NO",
                         "yes" if at else "", note + ", %.1f ms" % (1e3 * secs)])
    print("%d windows (corridor and model house, 3-6 frames, tracks complete in the window); "
          "errors in degrees against the provided cameras; within = rotation <= max(2x "
          "optimum, 0.1) and translation <= max(2x optimum, 0.5); at optimum = both <= 1.05x "
          "the optimum's.\n" % count)
    if args.rows:
        print(common.markdown_table(["window", "solver", "rotation", "translation dir",
                                     "within", "at optimum", "note"], rows))
        print()
    base = np.median(tally["PoseLib per pair"][2]) if "PoseLib per pair" in tally else np.nan
    srows = []
    for name, _ in solvers:
        within, at, secs, missed = tally[name][:4]
        med = np.median(secs)
        srows.append(["%s" % name, "%d / %d" % (within, count), "%d / %d" % (at, count),
                      "%.2f" % (1e3 * med), "%.2f" % (1e3 * max(secs)),
                      "%.2f" % (base / med), ", ".join(missed) if missed else "-"])
    print(common.markdown_table(["solver", "within", "at optimum", "median ms", "worst ms",
                                 "PoseLib median / median", "missed"], srows))
    print()
    print(error_table(solvers, tally, opt_errors))
    print("\n(%.0f s)" % (time.perf_counter() - t_all))


if __name__ == "__main__":
    main()
