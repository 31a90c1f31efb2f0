"""Diagnostic of the hybrid outliers of paper 000's Table 2 (issue 4): runs only hybrid (the
paper's iteration, refit_steps = 0) and hybrid default over bench_planar.py's scenes (same
seeds), flags the outliers with the paper's rule and characterises each one: the error that
flags it, the report, the geometry (s2/s1 of HD, spread of the translation directions), the
image residual of the answer and of the truth, and where the re-projection error's local
minimum is from the answer and from the truth (subsfm.refine, planar model).

    python bench/diag_table2.py [--trials 1000] [--tau 0.1-0.2] [--noises 0.5,1,1.5,2]
    python bench/diag_table2.py --summary      # counts by cause, every Table 2 cell

Causes (--summary): "exact" an answer with every error below bench_planar's floor
(1e-6 degrees); "data" the optimal answer (the re-projection minimum from the truth) is
flagged by the same limits, so the data support the error (the estimation limit);
"fixed point" the answer refines to that minimum, which is not flagged: the solve stopped
short of it (a fixed point of the linear steps, or a stop after <= 3 iterations, "early");
"basin" the answer refines to another, costlier minimum; "failed" the solve failed."""
import argparse
import sys

import numpy as np

import subsfm
from subsfm import eval as ev
from subsfm import small_baseline
from subsfm.refine import refine

METHODS = [("hybrid", dict(method="hybrid", refit_steps=0)), ("hybrid default", dict(method="hybrid"))]
MEASURES = ["rotation", "translation", "depth", "normal"]
TAUS_FIG5 = [(0.1, 0.2), (0.2, 0.3), (0.3, 0.4), (0.4, 0.5), (0.5, 0.6)]


def scene(tau, noise, trial):
    base = 100000 * (1 + TAUS_FIG5.index(tau))
    return ev.scene_small_baseline(motion="planar", tau=tau, noise_px=noise, seed=base + trial)


def errors_of(sc, R, T, Z, normal):
    return [ev.rotation_error_mean(sc.R, R), ev.translation_error(sc.T, T), ev.depth_error(sc.Z, Z),
            ev.normal_error(sc.normal, normal) if normal is not None else np.nan]


def reprojection_rms(x, R, T, Z):
    """RMS image distance (normalised units) of frames 1.. for points Z (x0, y0, 1)."""
    nf, np_ = x.shape[0], x.shape[1]
    X = np.c_[x[0], np.ones(np_)] * Z[:, None]
    s = 0.0
    for i in range(1, nf):
        w = (X - T[i]) @ R[i].T
        s += np.sum((w[:, :2] / w[:, 2:3] - x[i]) ** 2)
    return float(np.sqrt(s / ((nf - 1) * np_)))


def geometry(sc):
    """s2/s1 of the true camera centres (how planar vs linear), largest angle between
    translation directions (degrees)."""
    T = sc.T[1:]
    s = np.linalg.svd(T, compute_uv=False)
    u = T / np.linalg.norm(T, axis=1)[:, None]
    ang = np.degrees(np.arccos(np.clip(np.abs(u @ u.T), 0, 1))).max()
    return s[1] / s[0], ang


def solve(sc, kw):
    try:
        r = small_baseline(sc.x, **kw)
    except subsfm.Error as e:
        return None, [np.nan] * 4, str(e)
    return r, errors_of(sc, r.R, r.T, r.Z, r.normal), None


def refined(sc, R, T, Z, normal):
    try:
        o = refine(sc.x, R, T, Z=Z, planar=True, normal=normal, max_iterations=200)
    except subsfm.Error as e:
        return None, None
    return o, errors_of(sc, o.R, o.T, o.Z, o.normal)


def cause(sc, r, err, limits, floor=1e-6):
    """The cause of one outlier (see the module comment)."""
    if r is None:
        return "failed"
    if np.all(np.abs(err) < floor):
        return "exact"
    oa, _ = refined(sc, r.R, r.T, r.Z, r.normal)
    ot, et = refined(sc, sc.R, sc.T, sc.Z, sc.normal)
    if ot is None:
        return "failed"
    if any(e > l for e, l in zip(et, limits)):
        return "data"
    if oa is None or oa.cost > ot.cost * (1 + 1e-6):
        return "basin"
    return "fixed point" + (" (early)" if r.converged and r.iterations <= 3 else "")


def summary(trials):
    taus = [(0.1, 0.2), (0.2, 0.3), (0.3, 0.4)]
    noises = [0.0, 0.5, 1.0, 1.5, 2.0]
    print("| method | tau | " + " | ".join("%.1f px" % v for v in noises) + " |")
    print("|---|---|" + "---|" * len(noises))
    rows = {}
    for tau in taus:
        for noise in noises:
            scenes = [scene(tau, noise, t) for t in range(trials)]
            for name, kw in METHODS:
                res = [solve(sc, kw) for sc in scenes]
                e = np.array([r[1] for r in res], dtype=float)
                flags, _ = ev.outliers(e, 8.0)
                limits = np.nanmean(e, axis=0) + 8 * np.nanstd(e, axis=0)
                causes = {}
                for t in np.nonzero(flags)[0]:
                    c = cause(scenes[t], res[t][0], res[t][1], limits)
                    causes[c] = causes.get(c, 0) + 1
                text = "%d" % int(np.sum(flags))
                if causes:
                    text += " (" + ", ".join("%d %s" % (v, k) for k, v in sorted(causes.items())) + ")"
                rows.setdefault((name, tau), []).append(text)
            print("  tau %.1f-%.1f %.1f px done" % (tau + (noise,)), file=sys.stderr)
    for name, _ in METHODS:
        for tau in taus:
            print("| %s | %.1f-%.1f | %s |" % ((name,) + tau + (" | ".join(rows[(name, tau)]),)))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=1000)
    ap.add_argument("--tau", default="0.1-0.2")
    ap.add_argument("--noises", default="0.5,1,1.5,2")
    ap.add_argument("--quiet", action="store_true")
    ap.add_argument("--summary", action="store_true", help="counts by cause, every Table 2 cell")
    args = ap.parse_args()
    if args.summary:
        summary(args.trials)
        return
    tau = tuple(float(v) for v in args.tau.split("-"))
    for noise in [float(v) for v in args.noises.split(",")]:
        scenes = [scene(tau, noise, t) for t in range(args.trials)]
        for name, kw in METHODS:
            res = [solve(sc, kw) for sc in scenes]
            e = np.array([r[1] for r in res], dtype=float)
            flags, count = ev.outliers(e, 8.0)
            mean, std = np.nanmean(e, axis=0), np.nanstd(e, axis=0)
            print("\n## tau %s noise %.1f %s: %d outliers; limits %s" %
                  (args.tau, noise, name, count, np.round(mean + 8 * std, 3)))
            if args.quiet:
                continue
            for t in np.nonzero(flags)[0]:
                sc, (r, err, fail) = scenes[t], res[t]
                which = [m for k, m in enumerate(MEASURES) if not np.isfinite(err[k]) or err[k] > mean[k] + 8 * std[k]]
                s21, ang = geometry(sc)
                print("trial %d: flagged by %s; errors %s" % (t, which, np.round(err, 3)))
                if r is None:
                    print("   failed: %s" % fail)
                    continue
                print("   iters %d conv %d motion %s method %s sv %s s2/s1 HD %.4f; true s2/s1 %.4f max angle %.2f deg"
                      % (r.iterations, r.converged, r.motion, r.method, np.round(r.singular_values, 5),
                         r.singular_values[1] / r.singular_values[0], s21, ang))
                res_ans = reprojection_rms(sc.x, r.R, r.T, r.Z)
                res_true = reprojection_rms(sc.x, sc.R, sc.T, sc.Z)
                oa, ea = refined(sc, r.R, r.T, r.Z, r.normal)
                ot, et = refined(sc, sc.R, sc.T, sc.Z, sc.normal)
                print("   rms px: answer %.4f truth %.4f | refined cost: from answer %s from truth %s"
                      % (250 * res_ans, 250 * res_true, "%.6g" % oa.cost if oa else "fail",
                         "%.6g" % ot.cost if ot else "fail"))
                print("   refined errors: from answer %s from truth %s"
                      % (np.round(ea, 3) if ea else None, np.round(et, 3) if et else None))
                # the other method and other seeds on this scene
                alts = []
                for seed in (1, 2, 3):
                    kk = dict(kw, seed=seed)
                    ra, eea, _ = solve(sc, kk)
                    alts.append(np.round(eea, 2).tolist())
                print("   seeds 1-3 errors: %s" % alts)


if __name__ == "__main__":
    main()
