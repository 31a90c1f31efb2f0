"""Statuses of subsfm_sb_solve on linear scenes of the Table 1 generator (20 points, 8
frames, seeds 0..trials-1), motion forced to linear and auto, per 1000 windows: OK, far
points among the OK ones, NOT_CONVERGED, and each error status; with the median
translation error of the windows that returned outputs. Prints Markdown.

    python bench/linear_statuses.py [--trials 1000] [--taus 0.1-0.2,0.2-0.3] [--noises 0,0.5,1,1.5,2]"""
import argparse
import collections

import numpy as np

import common
import subsfm
from subsfm import eval as ev
from subsfm import small_baseline


def cell(tau, noise, motion, trials):
    c = collections.Counter()
    tr = []
    for seed in range(trials):
        sc = ev.scene_small_baseline(motion="linear", tau=tau, noise_px=noise, seed=seed)
        try:
            r = small_baseline(sc.x, motion=motion)
        except subsfm.Error as e:
            c[e.text] += 1
            continue
        c["OK" if r.status == 0 else subsfm.status_string(r.status)] += 1
        if r.status == 0 and getattr(r, "far_points", 0) > 0:
            c["far"] += 1
        tr.append(ev.translation_error(sc.T, r.T))
    return c, float(np.median(tr)) if tr else float("nan")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=common.trials(1000, 50))
    ap.add_argument("--taus", default="0.1-0.2,0.2-0.3")
    ap.add_argument("--noises", default="0,0.5,1,1.5,2")
    a = ap.parse_args()
    taus = [tuple(float(v) for v in t.split("-")) for t in a.taus.split(",")]
    noises = [float(v) for v in a.noises.split(",")]
    rows, cols = [], set()
    cells = {}
    for tau in taus:
        for noise in noises:
            for motion in ("linear", "auto"):
                cells[(tau, noise, motion)] = cell(tau, noise, motion, a.trials)
                cols |= set(cells[(tau, noise, motion)][0])
    errs = sorted(cols - {"OK", "far"})
    scale = 1000.0 / a.trials
    for (tau, noise, motion), (c, med) in cells.items():
        rows.append(["%.1f-%.1f" % tau, "%g" % noise, motion, "%g" % (scale * c["OK"]), "%g" % (scale * c["far"])]
                    + ["%g" % (scale * c[e]) for e in errs] + ["%.2f" % med])
    print("Linear scenes, %d per cell (seeds 0..%d), statuses per 1000 windows:\n" % (a.trials, a.trials - 1))
    print(common.markdown_table(["tau", "noise px", "motion", "OK", "of which with far points"] + errs
                                + ["median translation error"], rows))


if __name__ == "__main__":
    main()
