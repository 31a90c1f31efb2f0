"""Paper 000 section 4.1 for the planar methods: Table 2 (outliers), Figs. 3-4 (mean errors
against noise at tau 0.1-0.2 and 0.2-0.3) and Fig. 5 (mean errors against tau at 1 px), with
the optimal algorithm (scipy least squares from the ground truth) and the peers (OpenCV,
PoseLib, pairs (0, i)) on the same scenes. Prints Markdown; writes the raw errors to
$SUBSFM_BENCH_OUT/planar.json, from which bench/plot_planar.py draws bench/figures/planar_*.png.

    python bench/bench_planar.py [--trials 1000] [--optimal-trials 200] [--peer-trials 200]

Methods: the paper's four (linear motion, intersection, multiple b, hybrid) run as the paper's
iteration (refit_steps = 0) with the correction of the small-baseline approximation and the
column whitening on; "hybrid default" is subsfm's default solve (one refit step per
iteration, safeguarded). Scenes: the Table 1 generator (subsfm.eval.scene_small_baseline,
planar motion), seed = cell base + trial, the same geometry at every noise level.
Errors: the paper's measures in degrees (subsfm.eval); a failed solve counts as an outlier.
Outlier rule (paper): an error above its mean plus 8 standard deviations; means exclude
outliers (footnote 3). Here with an absolute floor: an error below OUTLIER_FLOOR_DEG
(1e-6 degrees, the noise-free accuracy the tests assert) is never an outlier. Without it the
relative rule flags exact answers at 0 px (errors of 1e-9..3e-8 degrees, set by the
iteration's tolerance, whose spread is all the rule sees); the paper's set-up had no exact
answers (no correction of the small-baseline approximation). Table 2 also prints the 0 px
counts without the floor."""
import argparse
import json
import sys
import time

import numpy as np

import common
import optimal
import peers
import subsfm
from subsfm import eval as ev
from subsfm import small_baseline

NOISES = [0.0, 0.5, 1.0, 1.5, 2.0]
TAUS = [(0.1, 0.2), (0.2, 0.3), (0.3, 0.4)]
TAUS_FIG5 = [(0.1, 0.2), (0.2, 0.3), (0.3, 0.4), (0.4, 0.5), (0.5, 0.6)]
# The linear motion algorithm "under the assumption of planar motion, i.e., with the fixed
# threshold set so that just the two largest singular values are used" (paper 000, section 4).
METHODS = [("linear motion", dict(method="linear_motion", refit_steps=0, motion="planar")),
           ("intersection", dict(method="intersection", refit_steps=0)),
           ("multiple b", dict(method="multiple_b", refit_steps=0)),
           ("hybrid", dict(method="hybrid", refit_steps=0)),
           ("hybrid default", dict(method="hybrid"))]
MEASURES = ["rotation", "translation", "depth", "normal"]
# Errors below this (degrees) are exact answers, never outliers (see the module comment).
OUTLIER_FLOOR_DEG = 1e-6
# Paper 000 Table 2 (outliers per 1000 trials): method -> tau -> counts at NOISES.
PAPER_TABLE2 = {
    "linear motion": {(0.1, 0.2): [0, 1, 2, 2, 9], (0.2, 0.3): [0, 1, 0, 1, 4], (0.3, 0.4): [0, 1, 0, 0, 3]},
    "intersection": {(0.1, 0.2): [0, 11, 18, 20, 28], (0.2, 0.3): [7, 6, 5, 19, 18], (0.3, 0.4): [7, 4, 9, 17, 19]},
    "multiple b": {(0.1, 0.2): [0, 0, 0, 1, 4], (0.2, 0.3): [0, 0, 0, 0, 1], (0.3, 0.4): [0, 0, 1, 0, 1]},
    "hybrid": {(0.1, 0.2): [0, 0, 0, 1, 3], (0.2, 0.3): [0, 0, 0, 1, 1], (0.3, 0.4): [0, 1, 0, 1, 1]},
}


def plane_normal(T):
    """Unit normal of the plane through 0 that best fits the centres T[1:] (least squares)."""
    return np.linalg.svd(np.asarray(T)[1:].T)[0][:, 2]


def errors_of(sc, R, T, Z, normal):
    e = [ev.rotation_error_mean(sc.R, R), ev.translation_error(sc.T, T), ev.depth_error(sc.Z, Z),
         np.nan if normal is None or not np.all(np.isfinite(normal)) or np.linalg.norm(normal) == 0
         else ev.normal_error(sc.normal, normal)]
    return [float(v) for v in e]


def run_method(sc, kw):
    """Errors (4) and seconds of one solve; NaN errors when it fails."""
    t0 = time.perf_counter()
    try:
        r = small_baseline(sc.x, **kw)
    except subsfm.Error:
        return [np.nan] * 4, time.perf_counter() - t0
    dt = time.perf_counter() - t0
    normal = r.normal
    if normal is None or not np.all(np.isfinite(normal)) or np.linalg.norm(normal) == 0:
        normal = plane_normal(r.T)  # methods without a normal of their own (linear motion)
    return errors_of(sc, r.R, r.T, r.Z, normal), dt


def scene(tau, noise, trial):
    base = 100000 * (1 + TAUS_FIG5.index(tau))
    return ev.scene_small_baseline(motion="planar", tau=tau, noise_px=noise, seed=base + trial)


def run_cell(tau, noise, trials, opt_trials, peer_trials):
    cell = {}
    scenes = [scene(tau, noise, t) for t in range(trials)]
    for name, kw in METHODS:
        errs, secs = zip(*[run_method(sc, kw) for sc in scenes])
        cell[name] = {"errors": [list(e) for e in errs], "seconds": list(secs)}
    if opt_trials:
        errs = []
        for sc in scenes[:opt_trials]:
            o = optimal.optimal_calibrated(sc.x, sc.R, sc.T, sc.Z)
            errs.append(errors_of(sc, o.R, o.T, o.Z, plane_normal(o.T)))
        cell["optimal"] = {"errors": errs}
    if peer_trials:
        for pname, fn in peers.PEERS.items():
            rows, secs = [], []
            for sc in scenes[:peer_trials]:
                res = fn(sc.x)
                rot, tr, failed = peers.direction_errors(sc.R, sc.T, res)
                rows.append([rot, tr, float(failed)])
                secs.append(res.seconds)
            cell[pname] = {"pair_errors": rows, "seconds": secs}
        # ours with the peers' measures (mean per-frame translation direction)
        for name, kw in METHODS:
            rows = []
            for sc in scenes[:peer_trials]:
                try:
                    r = small_baseline(sc.x, **kw)
                    m = common.motion_errors(sc.R, sc.T, sc.Z, r.R, r.T)
                    rows.append([m["rotation"], m["translation_per_frame"], 0.0])
                except subsfm.Error:
                    rows.append([np.nan, np.nan, 7.0])
            cell[name]["pair_errors"] = rows
    return cell


def outlier_flags(errors, floor=OUTLIER_FLOOR_DEG):
    """Outlier mask (ntrials,): the paper's rule (subsfm.eval.outliers, per parameter: an
    error above that parameter's mean plus 8 standard deviations, a non-finite error) with
    errors below `floor` degrees never flagged (floor 0: the paper's rule alone)."""
    e = np.asarray(errors, dtype=float)
    flags = np.zeros(e.shape[0], dtype=bool)
    for k in range(e.shape[1]):
        col, _ = ev.outliers(e[:, k:k + 1], 8.0)
        flags |= np.asarray(col, dtype=bool) & ~(np.abs(e[:, k]) < floor)
    return flags


def summarise(errors, floor=OUTLIER_FLOOR_DEG):
    """(outlier count, means without outliers (4)) by the paper's rule with the floor."""
    e = np.asarray(errors, dtype=float)
    flags = outlier_flags(e, floor)
    count = int(np.sum(flags))
    keep = ~flags
    means = np.nanmean(e[keep], axis=0) if keep.any() else np.full(e.shape[1], np.nan)
    return int(count), means


def key(tau, noise):
    return "tau %.1f-%.1f noise %.1f" % (tau[0], tau[1], noise)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=common.trials(1000, 20))
    ap.add_argument("--optimal-trials", type=int, default=common.trials(200, 5))
    ap.add_argument("--peer-trials", type=int, default=common.trials(100, 5))
    args = ap.parse_args()
    t_start = time.perf_counter()
    results = {}
    cells = [(tau, noise) for tau in TAUS for noise in NOISES]
    cells += [(tau, 1.0) for tau in TAUS_FIG5 if tau not in TAUS]
    for tau, noise in cells:
        with_opt = args.optimal_trials if (tau in TAUS[:2] or noise == 1.0) else 0
        with_peers = args.peer_trials if (noise == 1.0 and tau in TAUS) else 0
        results[key(tau, noise)] = run_cell(tau, noise, args.trials, with_opt, with_peers)
        print("  %s done (%.0f s)" % (key(tau, noise), time.perf_counter() - t_start), file=sys.stderr)
    out = common.out_dir() / "planar.json"
    out.write_text(json.dumps({"trials": args.trials, "optimal_trials": args.optimal_trials,
                               "peer_trials": args.peer_trials, "noises": NOISES,
                               "taus": [list(t) for t in TAUS], "taus_fig5": [list(t) for t in TAUS_FIG5],
                               "methods": [m for m, _ in METHODS], "results": results}))

    print("Planar scenes of the Table 1 generator (20 points, 8 frames), %d trials per cell; the\n"
          "paper's four methods as the paper's iteration (refit_steps = 0) with the correction and\n"
          "whitening; 'hybrid default' = subsfm's default solve. Raw errors: %s.\n"
          % (args.trials, out))
    print("### Table 2: outliers per %d trials (ours / paper's per 1000)\n" % args.trials)
    rows = []
    for name, _ in METHODS:
        for tau in TAUS:
            row = [name, "%.1f-%.1f" % tau]
            for i, noise in enumerate(NOISES):
                n, _ = summarise(results[key(tau, noise)][name]["errors"])
                paper = PAPER_TABLE2.get(name, {}).get(tau)
                row.append("%d / %s" % (n, paper[i] if paper else "-"))
            rows.append(row)
    print(common.markdown_table(["method", "tau"] + ["%.1f px" % n for n in NOISES], rows))
    print("\nOutlier rule: the paper's 8-sigma rule; errors below %g degrees are never outliers.\n"
          "0 px without that floor (the relative rule alone; every planar answer there is exact):\n"
          % OUTLIER_FLOOR_DEG)
    rows = [[name] + [summarise(results[key(tau, 0.0)][name]["errors"], 0.0)[0] for tau in TAUS]
            for name, _ in METHODS]
    print(common.markdown_table(["method"] + ["%.1f-%.1f, 0 px" % t for t in TAUS], rows))

    for fig, tau in (("Fig. 3", TAUS[0]), ("Fig. 4", TAUS[1])):
        print("\n### %s: mean errors (degrees, outliers removed) against noise, tau %.1f-%.1f\n" % ((fig,) + tau))
        rows = []
        for name in [m for m, _ in METHODS] + ["optimal"]:
            for k, meas in enumerate(MEASURES):
                row = [name, meas]
                for noise in NOISES:
                    c = results[key(tau, noise)]
                    row.append(summarise(c[name]["errors"])[1][k] if name in c else "-")
                rows.append(row)
        print(common.markdown_table(["method", "error"] + ["%.1f px" % n for n in NOISES], rows))

    print("\n### Fig. 5: mean errors (degrees, outliers removed) against tau, 1 px\n")
    rows = []
    for name in [m for m, _ in METHODS] + ["optimal"]:
        for k, meas in enumerate(MEASURES):
            row = [name, meas]
            for tau in TAUS_FIG5:
                c = results[key(tau, 1.0)]
                row.append(summarise(c[name]["errors"])[1][k] if name in c else "-")
            rows.append(row)
    print(common.markdown_table(["method", "error"] + ["%.1f-%.1f" % t for t in TAUS_FIG5], rows))

    print("\n### Against the optimal (same scenes, first %d of each cell, 1 px): mean error ratio\n"
          % args.optimal_trials)
    rows = []
    for tau in TAUS_FIG5:
        c = results[key(tau, 1.0)]
        if "optimal" not in c:
            continue
        m = len(c["optimal"]["errors"])
        _, opt = summarise(c["optimal"]["errors"])
        for name in ("multiple b", "hybrid", "hybrid default"):
            _, ours = summarise(c[name]["errors"][:m])
            rows.append(["%.1f-%.1f" % tau, name] + ["%.2f" % (a / b) for a, b in zip(ours, opt)])
    print(common.markdown_table(["tau", "method"] + ["%s / optimal" % m for m in MEASURES], rows))

    print("\n### Peers (same scenes, first %d of each cell, 1 px): rotation and per-frame translation-"
          "direction errors (degrees, means over all trials), time per window\n" % args.peer_trials)
    rows = []
    for tau in TAUS_FIG5:
        c = results[key(tau, 1.0)]
        if "opencv" not in c:
            continue
        for name in ("hybrid", "hybrid default", "opencv", "poselib"):
            pe = np.asarray(c[name]["pair_errors"], dtype=float)
            secs = c[name]["seconds"][:len(pe)]
            rows.append(["%.1f-%.1f" % tau, name, np.nanmean(pe[:, 0]), np.nanmedian(pe[:, 0]),
                         np.nanmean(pe[:, 1]), np.nanmedian(pe[:, 1]), int(np.sum(pe[:, 2])),
                         "%.2f" % (1e3 * np.median(secs))])
    print(common.markdown_table(["tau", "method", "rotation mean", "rotation median", "translation mean",
                                 "translation median", "failed pairs", "median ms (Python call)"], rows))
    print("\n(%.0f s)" % (time.perf_counter() - t_start))


if __name__ == "__main__":
    main()
