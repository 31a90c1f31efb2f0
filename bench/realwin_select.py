"""Model selection of the default solve on the generators (issue 11): confusion tables of the
chosen motion type for 3, 4, 5 and 8 frames, the default solve (GRIC on the fitted answers)
beside the paper's detection (select=False: s3, s2 of H D W against a noise level estimated
from s4.., or the ratio rule below 5 frames), and the stress families' errors against the
re-projection optimum started at the ground truth.

    python bench/realwin_select.py [--trials N] [--stress-trials N] [--part i/n]

Confusion: subsfm.scene_small_baseline (20 points, rotations up to 10 deg, tau 0.1-0.3,
1 px at f = 250), N scenes per true type and frame count; rows the true type, columns the
chosen one ("error" = an error status). At 3 frames general motion is planar (two translations
span a plane): its row counts planar as right.

Stress families: 3-6 frames, 9-200 points, tau 0.3-0.95 (the generator's limit is tau < 1),
rotations up to 20 deg, planar / linear / general motion, 0.5-2 px. The reference is the
re-projection optimum (bench/optimal.py), the lowest-cost minimum found from the ground
truth and from the default solve's answer (function reference: the optimum of the cost is
its global minimum, and a descent from the truth can stop in a local one). Per cell the
mean rotation and translation errors (degrees) of the default solve and of the optimum,
their ratios, the outliers by paper 000's rule (subsfm.outliers, 8 sigma,
on the default solve's rotation and translation errors) and the windows without an answer
(an error status or rotation only), on how many windows the ground-truth start was not
the best minimum, and on how many the default returned the robust stage's answer.
"""
import argparse
import time

import numpy as np

import common
import optimal
import subsfm

TYPES = ("general", "planar", "linear")
CHOICES = ("general", "planar", "linear", "rotation", "error")
# Another minimum: the answer's errors differ from the truth-started optimum's by more
# than SAME_MINIMUM (relative), and its refinement ends lower by more than LOWER_COST.
SAME_MINIMUM, LOWER_COST = 1e-2, 1e-6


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


def reference(s, answer):
    """The re-projection optimum of the window: the lowest-cost minimum of F over every
    track found from the ground truth and from the solver's own answer (its cameras, every
    track triangulated by the refinement; an answer whose outlier stage set tracks aside is
    refined over all of them too). A descent from the ground truth can stop in a local
    minimum that the solver's answer passes (at 9 points, 3 frames, 2 px): the reference is
    the best minimum found. Returns (result, 1 when the answer's minimum is the lower one
    by more than LOWER_COST of the cost; answers whose errors are within SAME_MINIMUM of the
    truth-started optimum's are at that minimum and not refined again)."""
    best = optimal.optimal_calibrated(s.x, s.R, s.T, s.Z)
    if answer is None or not np.all(np.isfinite(answer.T)) or np.linalg.norm(answer.T) == 0:
        return best, 0
    ea = common.motion_errors(s.R, s.T, s.Z, answer.R, answer.T)
    eb = common.motion_errors(s.R, s.T, s.Z, best.R, best.T)
    if all(abs(ea[k] - eb[k]) <= SAME_MINIMUM * eb[k] + 1e-9 for k in ("rotation", "translation")):
        return best, 0  # the answer is at the truth-started minimum: nothing to compare
    Z = np.where(answer.Z > 0, answer.Z, np.median(answer.Z[answer.Z > 0]) if np.any(answer.Z > 0) else 1.0)
    try:
        alt = optimal.optimal_calibrated(s.x, answer.R, answer.T, Z)
    except ValueError:
        return best, 0
    if alt.cost < best.cost * (1.0 - LOWER_COST):
        return alt, 1
    return best, 0


def stress(trials, part=(0, 1)):
    """The stress table's rows; part = (i, n): only the cells c with c % n == i are solved
    (the generator still draws every window, so each cell sees the same windows whatever
    the split: n processes on n cores give the table in n pieces)."""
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
    for c, (motion, nf, tau, noise) in enumerate(cells):
        e_s, e_o, fails, gt_not_best, fired = [], [], 0, 0, 0
        for t in range(trials):
            np_ = int(rng.choice([9, 20, 60, 200]))
            seed = int(rng.integers(1 << 30))
            if c % part[1] != part[0]:
                continue
            try:
                s = subsfm.scene_small_baseline(nf=nf, np=np_, motion=motion, tau=tau, noise_px=noise,
                                                max_rotation_deg=20.0, seed=seed)
            except subsfm.Error:
                continue
            try:
                r = subsfm.small_baseline(s.x)
                ok = r.motion != "rotation"
            except subsfm.Error:
                ok = False
            o, from_answer = reference(s, r if ok else None)
            gt_not_best += from_answer
            fired += ok and bool(r.stages & subsfm.lib.SUBSFM_SB_STAGE_OUTLIERS)  # the robust answer
            mo = common.motion_errors(s.R, s.T, s.Z, o.R, o.T)
            if not ok:
                fails += 1
                continue
            ms = common.motion_errors(s.R, s.T, s.Z, r.R, r.T)
            e_s.append([ms["rotation"], ms["translation"]])
            e_o.append([mo["rotation"], mo["translation"]])
        if c % part[1] != part[0]:
            continue
        e_s, e_o = np.asarray(e_s), np.asarray(e_o)
        if len(e_s) == 0:
            rows.append([motion, nf, "%.2f-%.2f" % tau, noise, 0, "-", "-", "-", "-", "-", fails,
                         gt_not_best, fired])
            continue
        outl = int(subsfm.outliers(e_s, 8.0)[1])
        ms, mo = e_s.mean(axis=0), e_o.mean(axis=0)
        rows.append([motion, nf, "%.2f-%.2f" % tau, noise, len(e_s), ms[0], mo[0], ms[0] / mo[0],
                     ms[1] / mo[1], "%d (%.1f%%)" % (outl, 100.0 * outl / len(e_s)), fails, gt_not_best,
                     fired])
    return rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=common.trials(100, 10))
    ap.add_argument("--stress-trials", type=int, default=common.trials(40, 4))
    ap.add_argument("--part", default="0/1", help="i/n: the stress cells c with c %% n == i only")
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
                                 "outliers (8 sigma)", "no answer", "GT start not the best minimum",
                                 "robust answer returned"],
                                stress(args.stress_trials, tuple(int(v) for v in args.part.split("/")))))
    print("\n(%.0f s)" % (time.perf_counter() - t0))


if __name__ == "__main__":
    main()
