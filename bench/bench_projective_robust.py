"""Issue 13, projective: gross outlier tracks (robust mode) and missing entries
(subsfm.projective(u, visible=)), on section 5.1 scenes at 1 px.

    .venv-bench/bin/python bench/bench_projective_robust.py [outliers|few|missing]

Outliers: a fraction of the tracks moved in every image by an independent
5-50 px displacement (uniform length, uniform direction). Reported: the
robust solve's sigma-hat on its inliers against the clean solve of the true
inliers (same scene without the outliers), outliers found, false alarms, CPU
time. Few: the false alarms with 15-30 tracks over 50 fresh seeds. Missing:
each entry unobserved with the given probability (images 0 and 1 keep every
track so that each is seen twice); sigma-hat against the complete-track
solve of the same scene. SUBSFM_BENCH_QUICK=1: 5 trials."""
import os
import sys
import time

import numpy as np

import subsfm

TRIALS = 5 if os.environ.get("SUBSFM_BENCH_QUICK") else 20


def outlier_scene(n, m, fraction, seed):
    u, _, _ = subsfm.scene_projective(n=n, m=m, noise_px=1.0, seed=seed)
    rng = np.random.default_rng(1000 + seed)
    bad = np.zeros(n, bool)
    bad[rng.choice(n, int(round(fraction * n)), replace=False)] = True
    moved = u.copy()
    k = bad.sum()
    length = rng.uniform(5.0, 50.0, (m, k))
    angle = rng.uniform(0.0, 2 * np.pi, (m, k))
    moved[:, bad, 0] += length * np.cos(angle)
    moved[:, bad, 1] += length * np.sin(angle)
    return u, moved, bad


def run_outliers():
    print("## Robust mode: outlier tracks (section 5.1, 1 px, %d trials per row; robust_subsets 100)" % TRIALS)
    print()
    print("| n | m | outliers | sigma-hat robust / clean: mean (max) | plain solve sigma-hat / clean: mean | "
          "outliers found | false alarms | robust CPU median (ms) | plain CPU median (ms) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for n, m in ((50, 10), (15, 10)):
        for fraction in (0.0, 0.05, 0.1, 0.2, 0.3):
            ratios, plain_ratios, found, total_out, alarms, total_in, t_rob, t_plain = [], [], 0, 0, 0, 0, [], []
            for t in range(TRIALS):
                u, moved, bad = outlier_scene(n, m, fraction, 500 + t)
                clean = subsfm.projective(u[:, ~bad])
                t0 = time.process_time()
                try:
                    plain = subsfm.projective(moved)
                    plain_ratios.append(plain.sigma_hat / clean.sigma_hat)
                except subsfm.Error:
                    plain_ratios.append(np.inf)
                t1 = time.process_time()
                r = subsfm.projective(moved, robust=True, robust_seed=t)
                t2 = time.process_time()
                t_plain.append(t1 - t0)
                t_rob.append(t2 - t1)
                ratios.append(r.sigma_hat / clean.sigma_hat)
                found += int(np.sum(bad & ~r.inliers))
                total_out += int(bad.sum())
                alarms += int(np.sum(~bad & ~r.inliers))
                total_in += int((~bad).sum())
            print("| %d | %d | %d%% | %.3f (%.3f) | %.2f | %s | %.2f%% | %.1f | %.2f |" % (
                n, m, round(100 * fraction), np.mean(ratios), np.max(ratios), np.mean(plain_ratios),
                "%.1f%%" % (100.0 * found / total_out) if total_out else "-", 100.0 * alarms / total_in,
                1e3 * np.median(t_rob), 1e3 * np.median(t_plain)))
            sys.stdout.flush()
    print()


def run_few_tracks():
    """The false alarms with few tracks (issue 13's 1% target): fresh seeds (3000 + t,
    robust_seed t), 50 trials per row (5 with SUBSFM_BENCH_QUICK)."""
    trials = 5 if os.environ.get("SUBSFM_BENCH_QUICK") else 50
    print("## Robust mode with few tracks: false alarms and outliers found (1 px, %d trials per row)" % trials)
    print()
    print("| n | m | outliers | false alarms | outliers found | sigma-hat robust / clean: worst | robust CPU median (ms) |")
    print("|---|---|---|---|---|---|---|")
    for n, m in ((15, 10), (15, 20), (30, 10)):
        for fraction in (0.0, 0.05, 0.1, 0.2, 0.3):
            alarms = total_in = found = total_out = 0
            worst, ts = 1.0, []
            for t in range(trials):
                u, moved, bad = outlier_scene(n, m, fraction, 3000 + t)
                clean = subsfm.projective(u[:, ~bad])
                t0 = time.process_time()
                r = subsfm.projective(moved, robust=True, robust_seed=t)
                ts.append(time.process_time() - t0)
                alarms += int(np.sum(~bad & ~r.inliers))
                total_in += int((~bad).sum())
                found += int(np.sum(bad & ~r.inliers))
                total_out += int(bad.sum())
                worst = max(worst, r.sigma_hat / clean.sigma_hat)
            print("| %d | %d | %d%% | %.2f%% | %s | %.3f | %.1f |" % (
                n, m, round(100 * fraction), 100.0 * alarms / total_in,
                "%.1f%%" % (100.0 * found / total_out) if total_out else "-", worst, 1e3 * np.median(ts)))
            sys.stdout.flush()
    print()


def run_missing():
    print("## Missing entries: subsfm.projective(u, visible=) (section 5.1, 1 px, %d trials per row)" % TRIALS)
    print()
    print("| n | m | missing | sigma-hat / complete-track solve's: mean (max) | iterations median | converged | CPU median (ms) |")
    print("|---|---|---|---|---|---|---|")
    for n, m in ((50, 10), (100, 20)):
        for fraction in (0.0, 0.1, 0.2, 0.3, 0.4, 0.5):
            ratios, its, conv, ts = [], [], 0, []
            for t in range(TRIALS):
                u, _, _ = subsfm.scene_projective(n=n, m=m, noise_px=1.0, seed=700 + t)
                rng = np.random.default_rng(2000 + t)
                vis = rng.random((m, n)) >= fraction
                vis[0, :] = vis[1, :] = True
                full = subsfm.projective(u)
                uu = u.copy()
                uu[~vis] = np.nan
                t0 = time.process_time()
                r = subsfm.projective(uu, visible=vis, max_iterations=2000)
                ts.append(time.process_time() - t0)
                ratios.append(r.sigma_hat / full.sigma_hat)
                its.append(r.iterations)
                conv += r.converged
            print("| %d | %d | %d%% | %.3f (%.3f) | %d | %d%% | %.1f |" % (
                n, m, round(100 * fraction), np.mean(ratios), np.max(ratios), np.median(its),
                round(100.0 * conv / TRIALS), 1e3 * np.median(ts)))
            sys.stdout.flush()
    print()


def main(argv):
    parts = argv[1:] or ["outliers", "few", "missing"]
    for p in parts:
        {"outliers": run_outliers, "few": run_few_tracks, "missing": run_missing}[p]()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
