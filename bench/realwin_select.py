"""Model selection of the default solve on the generators (issue 11): confusion tables of the
chosen motion type for 3, 4, 5 and 8 frames, the default solve (GRIC on the fitted answers)
beside the paper's detection (select=False: s3, s2 of H D W against a noise level estimated
from s4.., or the ratio rule below 5 frames), and the stress families' errors against the
re-projection optimum started at the ground truth.

    python bench/realwin_select.py [--trials N] [--stress-trials N]

Confusion: subsfm.scene_small_baseline (20 points, rotations up to 10 deg, tau 0.1-0.3,
1 px at f = 250), N scenes per true type and frame count; rows the true type, columns the
chosen one ("error" = an error status). At 3 frames general motion is planar (two translations
span a plane): its row counts planar as right.

Stress families: 3-6 frames, 9-200 points, tau 0.3-0.95 (the generator's limit is tau < 1),
rotations up to 20 deg, planar / linear / general motion, 0.5-2 px. Per cell the mean
rotation and translation errors (degrees) of the default solve and of the optimum
(bench/optimal.py), their ratios, the outliers by paper 000's rule (subsfm.outliers, 8 sigma,
on the default solve's rotation and translation errors) and the windows without an answer
(an error status or rotation only).
"""
import argparse
import time

import numpy as np

import common
import optimal
import subsfm

TYPES = ("general", "planar", "linear")
CHOICES = ("general", "planar", "linear", "rotation", "error")


def chosen(x, **kw):
    try:
        return subsfm.small_baseline(x, **kw).motion
    except subsfm.Error:
        return "error"


def confusion(trials):
    out = []
    for nf in (3, 4, 5, 8):
        for select in (True, False):
            rows, right, total = [], 0, 0
            for truth in TYPES:
                counts = dict.fromkeys(CHOICES, 0)
                for seed in range(trials):
                    s = subsfm.scene_small_baseline(nf=nf, np=20, motion=truth, tau=(0.1, 0.3),
                                                    noise_px=1.0, seed=1000 * nf + seed)
                    counts[chosen(s.x, select=select)] += 1
                want = "planar" if (truth == "general" and nf == 3) else truth
                right += counts[want]
                total += trials
                rows.append([truth] + [counts[c] for c in CHOICES])
            out.append((nf, select, rows, right, total))
    return out


def stress(trials):
    rng = np.random.default_rng(11)
    cells = []
    for motion in TYPES:
        for nf in (3, 4, 6):
            if motion == "general" and nf == 3:
                continue
            for tau in ((0.3, 0.6), (0.6, 0.95)):
                for noise in (0.5, 2.0):
                    cells.append((motion, nf, tau, noise))
    rows = []
    for motion, nf, tau, noise in cells:
        e_s, e_o, fails = [], [], 0
        for t in range(trials):
            np_ = int(rng.choice([9, 20, 60, 200]))
            seed = int(rng.integers(1 << 30))
            try:
                s = subsfm.scene_small_baseline(nf=nf, np=np_, motion=motion, tau=tau, noise_px=noise,
                                                max_rotation_deg=20.0, seed=seed)
            except subsfm.Error:
                continue
            o = optimal.optimal_calibrated(s.x, s.R, s.T, s.Z)
            mo = common.motion_errors(s.R, s.T, s.Z, o.R, o.T)
            try:
                r = subsfm.small_baseline(s.x)
                ok = r.motion != "rotation"
            except subsfm.Error:
                ok = False
            if not ok:
                fails += 1
                continue
            ms = common.motion_errors(s.R, s.T, s.Z, r.R, r.T)
            e_s.append([ms["rotation"], ms["translation"]])
            e_o.append([mo["rotation"], mo["translation"]])
        e_s, e_o = np.asarray(e_s), np.asarray(e_o)
        if len(e_s) == 0:
            rows.append([motion, nf, "%.2f-%.2f" % tau, noise, 0, "-", "-", "-", "-", "-", fails])
            continue
        outl = int(subsfm.outliers(e_s, 8.0)[1])
        ms, mo = e_s.mean(axis=0), e_o.mean(axis=0)
        rows.append([motion, nf, "%.2f-%.2f" % tau, noise, len(e_s), ms[0], mo[0], ms[0] / mo[0],
                     ms[1] / mo[1], "%d (%.1f%%)" % (outl, 100.0 * outl / len(e_s)), fails])
    return rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=common.trials(100, 10))
    ap.add_argument("--stress-trials", type=int, default=common.trials(40, 4))
    args = ap.parse_args()
    t0 = time.perf_counter()
    print("Chosen motion type, 20 points, tau 0.1-0.3, 1 px, %d scenes per row:\n" % args.trials)
    for nf, select, rows, right, total in confusion(args.trials):
        print("%d frames, %s: %d / %d right\n" % (
            nf, "default solve (GRIC)" if select else "paper's detection (select=False)", right, total))
        print(common.markdown_table(["true type"] + list(CHOICES), rows))
        print()
    print("Stress families (%d windows per cell, 9/20/60/200 points drawn, rotations up to 20 deg): "
          "mean errors (deg) of the default solve against the optimum from the ground truth\n"
          % args.stress_trials)
    print(common.markdown_table(["motion", "frames", "tau", "px", "windows", "rotation",
                                 "optimum rotation", "rotation ratio", "translation ratio",
                                 "outliers (8 sigma)", "no answer"], stress(args.stress_trials)))
    print("\n(%.0f s)" % (time.perf_counter() - t0))


if __name__ == "__main__":
    main()
