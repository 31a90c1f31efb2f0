"""subsfm.refine / subsfm.refine_projective against scipy.optimize.least_squares on the
same problems (bench/optimal.py: trf, analytic sparse Jacobian, started from the same
values): the final costs must agree (relative difference below 1e-6) and the speed ratio
is reported (goal: subsfm at least 20x faster). Then the robust loss with 10% of the
tracks corrupted by 20-50 px. Prints Markdown. SUBSFM_BENCH_QUICK=1: few trials."""
import sys
import time

import numpy as np

import bench_refine_columns as rc
import common
import optimal
import subsfm


def _perturb(rng, R, T, X, deg=0.5, rel=0.05):
    R2 = R.copy()
    for i in range(1, len(R)):
        R2[i] = common.random_rotation(rng, deg) @ R[i]
    T2 = T * (1.0 + rel * rng.normal(size=T.shape))
    T2[0] = 0.0
    return R2, T2, X * (1.0 + rel * rng.normal(size=X.shape))


def _time(fn, budget=0.2):
    """Median seconds of fn() over at least 3 calls and about `budget` seconds."""
    return common.median_time(fn, repeat=3, min_total=budget)


def calibrated_rows(rng, trials):
    # scipy's exact (dense) trust-region steps up to 400 unknowns: with LSMR steps the
    # 100x10 problems (353 unknowns) stop at max_nfev before converging (measured)
    optimal.DENSE_MAX = 400
    rows, worst = [], 0.0
    cases = [("20x8, 1 px, GT start (optimal)", 20, 8, 1.0, False),
             ("20x8, 1 px, perturbed start", 20, 8, 1.0, True),
             ("100x10, 1 px, perturbed start", 100, 10, 1.0, True),
             ("500x10, 1 px, perturbed start", 500, 10, 1.0, True)]
    for name, n, nf, noise, perturb in cases:
        rel, ts, tq, its, nfev, conv = [], [], [], [], [], []
        for _ in range(trials if n <= 100 else max(2, trials // 10)):
            sc = common.synthetic_scene(rng, nf=nf, np_=n, tau=(0.1, 0.3), noise_px=noise)
            R0, T0, X0 = (_perturb(rng, sc["R"], sc["T"], sc["X"]) if perturb
                          else (sc["R"], sc["T"], sc["X"]))
            ours = subsfm.refine(sc["x"], R0, T0, X=X0)
            ref = optimal.optimal_calibrated(sc["x"], R0, T0, X0[:, 2], X=X0)
            F_ref = 2.0 * ref.cost  # scipy reports F / 2
            rel.append((ours.cost - F_ref) / F_ref)
            ts.append(_time(lambda: subsfm.refine(sc["x"], R0, T0, X=X0)))
            tq.append(ref.seconds)
            its.append(ours.iterations)
            nfev.append(ref.nfev)
            conv.append(ref.status > 0)
        r = np.array(rel)
        worst = max(worst, float(np.max(np.abs(r))))
        rows.append([name, len(r), float(np.max(np.abs(r))), float(np.mean(r < 0)),
                     float(np.mean(conv)), float(np.median(its)), float(np.median(nfev)),
                     np.median(ts) * 1e3,
                     np.median(tq) * 1e3, np.median(tq) / np.median(ts)])
    return rows, worst


def _projective_scene(rng, m, n, noise_px):
    # bench/optimal.py's paper-001-like scene: points in a 400-unit box, cameras ~2000 away
    return optimal._projective_scene(rng, m=m, n=n, noise_px=noise_px)


def projective_rows(rng, trials):
    rows, worst = [], 0.0
    for name, m, n, perturb in (("30x10, 1 px, GT start", 10, 30, False),
                                ("30x10, 1 px, perturbed start", 10, 30, True),
                                ("100x10, 1 px, GT start", 10, 100, False)):
        rel, ts, tq, sig_ours, sig_ref = [], [], [], [], []
        for _ in range(trials):
            u, P, Xh = _projective_scene(rng, m, n, 1.0)
            X = Xh.T.copy()  # subsfm: X[4][n]
            if perturb:
                P = P * (1 + 1e-3 * rng.normal(size=P.shape))
                X = X * (1 + 1e-3 * rng.normal(size=X.shape))
            ours = subsfm.refine_projective(u, P, X)
            ref = optimal.optimal_projective(u, P, X.T)
            d = 2 * m * n - 3 * n - 11 * m + 15
            F_ref = ref.sigma_hat ** 2 * d  # F in px^2 without the zero-cost gauge residuals
            rel.append((ours.cost - F_ref) / F_ref)
            sig_ours.append(np.sqrt(ours.cost / d))
            sig_ref.append(ref.sigma_hat)
            ts.append(_time(lambda: subsfm.refine_projective(u, P, X)))
            tq.append(ref.seconds)
        r = np.array(rel)
        worst = max(worst, float(np.max(np.abs(r))))
        rows.append([name, len(r), float(np.max(np.abs(r))), float(np.mean(r < 0)),
                     float(np.mean(sig_ours)), float(np.mean(sig_ref)), np.median(ts) * 1e3,
                     np.median(tq) * 1e3, np.median(tq) / np.median(ts)])
    return rows, worst


def _angle(a, b):
    return common.vector_angle_deg(a, b)


def robust_rows(rng, trials):
    """10% of the tracks with 20-50 px errors in every frame (random directions), 1 px
    noise elsewhere, refined from the ground truth: mean errors of the clean parameters."""
    sums = {k: np.zeros(3) for k in ("clean data", "corrupted, no loss", "corrupted, Huber 2 px",
                                     "corrupted, Cauchy 2 px")}
    for _ in range(trials):
        sc = common.synthetic_scene(rng, nf=8, np_=20, tau=(0.2, 0.4), noise_px=1.0)
        nbad = 2
        xb = sc["x"].copy()
        mag = rng.uniform(20, 50, (8, nbad)) / sc["focal"]
        ang = rng.uniform(0, 2 * np.pi, (8, nbad))
        xb[:, :nbad, 0] += mag * np.cos(ang)
        xb[:, :nbad, 1] += mag * np.sin(ang)
        for key, x, kw in (("clean data", sc["x"], {}), ("corrupted, no loss", xb, {}),
                           ("corrupted, Huber 2 px", xb, dict(loss="huber")),
                           ("corrupted, Cauchy 2 px", xb, dict(loss="cauchy"))):
            o = subsfm.refine(x, sc["R"], sc["T"], X=sc["X"], loss_scale_px=2.0,
                              focal_px=sc["focal"], **kw)
            sums[key] += [common.rotation_error_deg(sc["R"][1:], o.R[1:]).mean(),
                          _angle(sc["T"][1:], o.T[1:]), _angle(sc["Z"][nbad:], o.Z[nbad:])]
    base = sums["clean data"]
    return [[k, *(v / trials), *(v / base)] for k, v in sums.items()]


def real_rows():
    """Real windows (bench/datasets.py), refined from the ground truth by both."""
    import datasets
    if datasets.data_dir() is None:
        return None, 0.0
    rows, worst = [], 0.0
    for name, start, nf in (("corridor", 0, 5), ("model_house", 0, 3), ("wadham_college", 0, 5),
                            ("merton_college_1", 0, 3)):
        w = datasets.window(name, start, nf)
        X0 = w.Z[:, None] * np.hstack([w.model_points()[0], np.ones((w.n_points, 1))])
        ours = subsfm.refine(w.x, w.R, w.T, X=X0)
        ref = optimal.optimal_calibrated(w.x, w.R, w.T, w.Z, X=X0)
        rel = (ours.cost - 2 * ref.cost) / (2 * ref.cost)
        worst = max(worst, abs(rel))
        t = _time(lambda: subsfm.refine(w.x, w.R, w.T, X=X0))
        rows.append(["calibrated %s %d-%d (%d pts)" % (name, start, start + nf - 1, w.n_points),
                     rel, t * 1e3, ref.seconds * 1e3, ref.seconds / t])
    for name, start, nf in (("dinosaur", 21, 3), ("dinosaur", 20, 5), ("model_house", 0, 5)):
        w = datasets.window(name, start, nf)
        ours = subsfm.refine_projective(w.u, w.P, w.X.T)
        ref = optimal.optimal_projective(w.u, w.P, w.X)
        d = 2 * nf * w.n_points - 3 * w.n_points - 11 * nf + 15
        F_ref = ref.sigma_hat ** 2 * d
        rel = (ours.cost - F_ref) / F_ref
        worst = max(worst, abs(rel))
        t = _time(lambda: subsfm.refine_projective(w.u, w.P, w.X.T))
        rows.append(["projective %s %d-%d (%d pts)" % (name, start, start + nf - 1, w.n_points),
                     rel, t * 1e3, ref.seconds * 1e3, ref.seconds / t])
    return rows, worst


def paper001_rows(trials):
    """Paper 001, Tables 1 and 2 (15 points, 10 images; 5.1 random and 5.2 slowly varying
    cameras): sigma-hat of subsfm.projective (the paper's method), after
    subsfm.refine_projective from its output, and after refinement from the ground truth."""
    if not hasattr(subsfm, "projective") or not hasattr(subsfm, "scene_projective"):
        return None
    m, n = 10, 15
    d = 2 * m * n - 3 * n - 11 * m + 15
    rows = []
    for slowly in (False, True):
        for sigma in (0.0, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0):
            fact, ref, gt, fails, ts = [], [], [], 0, []
            for seed in range(trials):
                u, P, X = subsfm.scene_projective(n=n, m=m, slowly_varying=slowly,
                                                  noise_px=sigma, seed=seed)
                r = subsfm.projective(u)
                fact.append(r.sigma_hat)
                try:
                    t0 = time.perf_counter()
                    q = subsfm.refine_projective(u, r.P, r.X)
                    ts.append(time.perf_counter() - t0)
                    ref.append(np.sqrt(q.cost / d))
                except subsfm.Error:
                    fails += 1
                gt.append(np.sqrt(subsfm.refine_projective(u, P, X).cost / d))
            ratio = (lambda v: np.mean(v) / sigma if sigma > 0 else float("nan"))
            rows.append(["5.2" if slowly else "5.1", sigma, np.mean(fact), np.mean(ref),
                         np.mean(gt), ratio(fact), ratio(ref), fails,
                         np.median(ts) * 1e3 if ts else float("nan")])
    return rows


def paper000_rows(trials):
    """Paper 000, Figs. 3 and 4 (Table 1 scenes, planar motion, tau 0.1-0.2 and 0.2-0.3):
    mean errors of the hybrid algorithm, of hybrid + refine (planar model, from the
    hybrid's output), and of the optimal algorithm started from the ground truth with the
    planar model and with general motion (its normal from the refined T). Means leave out
    each method's outliers (the 8-sigma rule, subsfm.outliers), as the paper's do."""
    if not hasattr(subsfm, "small_baseline") or not hasattr(subsfm, "scene_small_baseline"):
        return None
    rows = []
    names = ("hybrid", "hybrid + refine", "optimal (planar)", "optimal (general)")
    for tau in ((0.1, 0.2), (0.2, 0.3)):
        for noise in (0.0, 0.5, 1.0, 1.5, 2.0):
            err = {k: [] for k in names}
            for seed in range(trials):
                sc = subsfm.scene_small_baseline(motion="planar", tau=tau, noise_px=noise,
                                                 seed=seed)

                def errs(R, T, Z, n):
                    return [subsfm.rotation_error_mean(sc.R, R), subsfm.translation_error(sc.T, T),
                            subsfm.depth_error(sc.Z, Z), subsfm.normal_error(sc.normal, n)]
                h = subsfm.small_baseline(sc.x, motion="planar", method="hybrid")
                err["hybrid"].append(errs(h.R, h.T, h.Z, h.normal))
                try:
                    r = rc.refined(sc.x, h.R, h.T, h.Z, planar=True, normal=h.normal)
                    err["hybrid + refine"].append(errs(r.R, r.T, r.Z, r.normal))
                except subsfm.Error:
                    err["hybrid + refine"].append([np.inf] * 4)
                o = rc.optimal(sc.x, sc.R, sc.T, sc.Z, planar=True, normal=sc.normal)
                err["optimal (planar)"].append(errs(o.R, o.T, o.Z, o.normal))
                g = rc.optimal(sc.x, sc.R, sc.T, sc.Z)
                err["optimal (general)"].append(errs(g.R, g.T, g.Z, rc.normal_of(g.T)))
            means = {}
            for k in names:
                e = np.array(err[k])
                mask, count = subsfm.outliers(e) if noise > 0 else (np.zeros(len(e), bool), 0)
                means[k] = e[~mask].mean(axis=0)
                rows.append(["%g-%g" % tau, noise, k, *means[k], count])
            if noise == 0:
                continue  # both at rounding level (1e-13 degrees): no ratio
            ratio = means["hybrid + refine"] / means["optimal (planar)"]
            rows.append(["%g-%g" % tau, noise, "(hybrid + refine) / optimal (planar)",
                         *ratio, ""])
    return rows


def main():
    rng = np.random.default_rng(2026)
    trials = common.trials(50, 5)
    print("Calibrated (paper 000 scenes of bench/common.py, tau 0.1-0.3): subsfm.refine "
          "against scipy least_squares (trf, analytic Jacobian, dense up to 400 "
          "unknowns, LSMR above), both from the same start. rel dF = (F_subsfm - F_scipy) / "
          "F_scipy; 'subsfm lower' the fraction of trials where subsfm's cost is lower; "
          "'scipy converged' the fraction where scipy met a tolerance before max_nfev = 200 "
          "(above 400 unknowns its LSMR steps do not). "
          "Times: median wall time of one call from Python (subsfm includes the shim).\n")
    rows, w1 = calibrated_rows(rng, trials)
    print(common.markdown_table(["problem", "trials", "max abs rel dF", "subsfm lower",
                                 "scipy converged", "subsfm iterations", "scipy evals",
                                 "subsfm ms", "scipy ms", "speed ratio"], rows))
    print("\nProjective (bench/optimal.py's paper-001-like scenes: 400-unit box, cameras "
          "~2000 away, f ~1000 px): subsfm.refine_projective against scipy bundle "
          "adjustment (Hartley-normalised, unit-norm constraints as residuals). "
          "sigma-hat = sqrt(F / d), d = 2mn - 3n - 11m + 15, noise sigma = 1 px.\n")
    prow, w2 = projective_rows(rng, max(3, trials // 2))
    print(common.markdown_table(["problem", "trials", "max abs rel dF", "subsfm lower",
                                 "sigma-hat subsfm", "sigma-hat scipy", "subsfm ms", "scipy ms",
                                 "speed ratio"], prow))
    print("\nRobust loss: 20 points x 8 frames, 1 px noise, 2 of 20 tracks (10%) moved by "
          "20-50 px in every frame; refined from the ground truth. Mean errors over the "
          "clean parameters (rotation, translation direction, depths of the clean points, "
          "degrees) and their ratio to the run on uncorrupted data (goal: <= 1.5).\n")
    print(common.markdown_table(["data / loss", "rotation deg", "translation deg", "depth deg",
                                 "rotation ratio", "translation ratio", "depth ratio"],
                                robust_rows(rng, trials)))
    p0 = paper000_rows(common.trials(100, 5))
    if p0 is not None:
        print("\nPaper 000, Figs. 3-4: planar motion, Table 1 scenes (subsfm.scene_small_baseline), "
              "mean errors in degrees without outliers (8-sigma rule). Goal: hybrid + refine "
              "within 1.05x of optimal.\n")
        print(common.markdown_table(["tau", "noise px", "method", "rotation", "translation",
                                     "depth", "normal", "outliers"], p0))
    p1 = paper001_rows(common.trials(50, 5))
    if p1 is not None:
        print("\nPaper 001, Tables 1 (5.1) and 2 (5.2): 15 points, 10 images, sigma-hat in px "
              "(41) of subsfm.projective, after subsfm.refine_projective from its output, and "
              "after refinement from the ground truth (the optimum); the paper prints about "
              "1.7 sigma for its method. Goal after refinement: sigma-hat / sigma <= 1.05 for "
              "sigma >= 0.5.\n")
        print(common.markdown_table(["experiment", "sigma px", "sigma-hat factorization",
                                     "sigma-hat refined", "sigma-hat optimum (GT start)",
                                     "factorization / sigma", "refined / sigma",
                                     "refine failures", "refine ms"], p1))
    rrows, w3 = real_rows()
    if rrows is not None:
        print("\nReal windows (bench/datasets.py), both refined from the ground truth:\n")
        print(common.markdown_table(["window", "rel dF", "subsfm ms", "scipy ms", "speed ratio"],
                                    rrows))
    ok = w1 < 1e-6 and w2 < 1e-6 and w3 < 1e-6
    print("\nsame final cost as scipy (max relative difference %.2e calibrated, %.2e "
          "projective, %.2e real windows): %s" % (w1, w2, w3, "ok" if ok else "FAIL"))
    return ok


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
