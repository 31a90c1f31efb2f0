"""Benchmarks of the small-baseline solver (issue 3, paper 000 sections 2 and 3.4).

Tables (Markdown on stdout):
  1. accuracy against noise (0 - 2 px; tau 0.1-0.2 and 0.2-0.3; general motion): mean
     rotation, translation and depth errors (degrees) of subsfm.small_baseline (motion
     forced general), with the paper's outlier rule (8 sigma, outliers left out of the
     means); the paper's linear-motion baseline alongside;
  2. at 1 px: subsfm against the optimal algorithm (scipy least_squares from the ground
     truth, bench/optimal.py) on the same scenes: the ratio of the mean errors;
  3. motion-type detection: the confusion table of motion="auto" over scenes of each type
     at 1 px, and the mean errors of auto against forcing the true type;
  4. noise-free errors against tau with the correction of the small-baseline
     approximation on and off (the paper as printed).
SUBSFM_BENCH_QUICK=1 runs few trials. Regenerate: `make bench` (or
SUBSFM_BENCH_ONLY=smallbase make bench)."""
import sys
import time

import numpy as np

import common
import subsfm

F = 250.0  # focal length in pixels: 500 px image, 90 degree field of view (Table 1)


def errs(s, r):
    return [subsfm.rotation_error_mean(s.R, r.R), subsfm.translation_error(s.T, r.T),
            subsfm.depth_error(s.Z, r.Z)]


def solve_all(scenes, **kw):
    """Errors (n, 3) of small_baseline on scenes; failures as inf (counted as outliers)."""
    out = np.full((len(scenes), 3), np.inf)
    motions = []
    for k, s in enumerate(scenes):
        try:
            r = subsfm.small_baseline(s.x, **kw)
        except subsfm.Error:
            motions.append("error")
            continue
        motions.append(r.motion)
        if r.motion != "rotation":
            out[k] = errs(s, r)
    return out, motions


def mean_without_outliers(e):
    mask, count = subsfm.outliers(e)
    return e[~mask].mean(axis=0), count


def scenes_for(motion, tau, noise, n, seed0):
    return [subsfm.scene_small_baseline(motion=motion, tau=tau, noise_px=noise, seed=seed0 + k)
            for k in range(n)]


def accuracy_vs_noise(n):
    rows = []
    for tau in [(0.1, 0.2), (0.2, 0.3)]:
        for noise in [0.0, 0.5, 1.0, 1.5, 2.0]:
            sc = scenes_for("general", tau, noise, n, 10000)
            e, _ = solve_all(sc, motion="general")
            m, out = mean_without_outliers(e)
            eb, _ = solve_all(sc, motion="general", method="linear_motion")
            mb, outb = mean_without_outliers(eb)
            rows.append(["%.1f-%.1f" % tau, noise, m[0], m[1], m[2], out, mb[0], mb[1], mb[2], outb])
    print("Mean errors (degrees) of general motion, %d trials per row, outliers (8 sigma) left out.\n" % n)
    print(common.markdown_table(
        ["tau", "noise px", "rotation", "translation", "depth", "outliers",
         "baseline [7] rotation", "baseline translation", "baseline depth", "baseline outliers"], rows))


def against_optimal(n):
    import optimal
    rows = []
    for tau in [(0.1, 0.2), (0.2, 0.3)]:
        sc = scenes_for("general", tau, 1.0, n, 20000)
        e, _ = solve_all(sc, motion="general")
        eo = np.full((n, 3), np.inf)
        for k, s in enumerate(sc):
            o = optimal.optimal_calibrated(s.x, s.R, s.T, s.Z)
            eo[k] = [subsfm.rotation_error_mean(s.R, o.R), subsfm.translation_error(s.T, o.T),
                     subsfm.depth_error(s.Z, o.Z)]
        both = np.hstack([e, eo])
        mask, count = subsfm.outliers(both)
        m, mo = e[~mask].mean(axis=0), eo[~mask].mean(axis=0)
        rows.append(["%.1f-%.1f" % tau, m[0], mo[0], m[0] / mo[0], m[1], mo[1], m[1] / mo[1],
                     m[2], mo[2], m[2] / mo[2], count])
    print("1 px, general motion, %d trials per row; outliers (8 sigma over both) left out.\n" % n)
    print(common.markdown_table(
        ["tau", "rotation", "optimal", "ratio", "translation", "optimal", "ratio", "depth",
         "optimal", "ratio", "outliers"], rows))


def detection(n):
    names = ["general", "planar", "linear"]
    rows, rows_err = [], []
    for tau in [(0.1, 0.2), (0.2, 0.3)]:
        for true in names:
            sc = scenes_for(true, tau, 1.0, n, 30000)
            e_auto, motions = solve_all(sc, noise_sigma=None)
            counts = [motions.count(m) for m in names]
            other = n - sum(counts)
            rows.append(["%.1f-%.1f" % tau, true] + ["%.1f%%" % (100.0 * c / n) for c in counts]
                        + [other])
            e_forced, _ = solve_all(sc, motion=true)
            ma, _ = mean_without_outliers(e_auto)
            mf, _ = mean_without_outliers(e_forced)
            rows_err.append(["%.1f-%.1f" % tau, true, ma[0], mf[0], ma[0] / mf[0], ma[1], mf[1],
                             ma[1] / mf[1], ma[2], mf[2], ma[2] / mf[2]])
    print("Detected motion type (motion=\"auto\", no noise level given), 1 px, %d scenes per row.\n" % n)
    print(common.markdown_table(["tau", "true type", "general", "planar", "linear", "other"], rows))
    print("\nMean errors (degrees, outliers left out) of motion=\"auto\" against forcing the true type.\n")
    print(common.markdown_table(["tau", "true type", "rotation auto", "forced", "ratio",
                                 "translation auto", "forced", "ratio", "depth auto", "forced",
                                 "ratio"], rows_err))


def correction_curve(n):
    rows = []
    for lo in [0.1, 0.2, 0.3, 0.4, 0.5]:
        tau = (lo, lo + 0.1)
        sc = scenes_for("general", tau, 0.0, n, 40000)
        on, _ = solve_all(sc, motion="general")
        off, _ = solve_all(sc, motion="general", correct_approximation=False)
        fin = np.isfinite(off).all(axis=1)
        rows.append(["%.1f-%.1f" % tau, on.max(axis=0).max(), off[fin].mean(axis=0)[0],
                     off[fin].mean(axis=0)[1], off[fin].mean(axis=0)[2], int((~fin).sum())])
    print("Noise-free general motion, %d scenes per row: largest error with the correction (on),\n"
          "mean errors without it (the paper as printed), failures without it.\n" % n)
    print(common.markdown_table(["tau", "on: max error", "off: rotation", "off: translation",
                                 "off: depth", "off: failures"], rows))


def main(argv):
    which = argv[1] if len(argv) > 1 else "all"
    t0 = time.time()
    if which in ("all", "noise"):
        print("### Accuracy against noise\n")
        accuracy_vs_noise(common.trials(500, 20))
    if which in ("all", "optimal"):
        print("\n### Against the optimal algorithm at 1 px\n")
        against_optimal(common.trials(500, 10))
    if which in ("all", "detection"):
        print("\n### Motion-type detection\n")
        detection(common.trials(1000, 30))
    if which in ("all", "correction"):
        print("\n### Correction of the small-baseline approximation\n")
        correction_curve(common.trials(200, 10))
    print("\n(%.0f s)" % (time.time() - t0))


if __name__ == "__main__":
    main(sys.argv)
