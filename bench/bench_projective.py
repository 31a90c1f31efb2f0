"""Paper 001 (iterative projective factorization): Tables 1 and 2, Figs. 2-5 as PNG,
real data (dinosaur windows, model house) and the scale run n = 5000, m = 36.

    sh bench/run.sh build                      (all benchmarks; SUBSFM_BENCH_ONLY=projective)
    .venv-bench/bin/python bench/bench_projective.py [tables|figures|real|scale|accel ...]

Prints Markdown. Figures go to bench/figures/ (committed, small) unless
SUBSFM_BENCH_FIGURES is set. SUBSFM_BENCH_QUICK=1 runs 10 trials per cell."""
import os
import pathlib
import sys
import time

import numpy as np

import common
import subsfm

SIGMAS = (0.0, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0)
PAPER = {False: (0.01, 0.2, 0.3, 0.9, 1.7, 3.4, 8.6),   # Table 1 (section 5.1), sigma-hat
         True: (0.03, 0.2, 0.3, 0.8, 1.6, 3.1, 7.1)}    # Table 2 (section 5.2)
HERE = pathlib.Path(__file__).resolve().parent


def fmt(v, digits=3):
    return "%.*g" % (digits, v)


def table(slow, trials):
    rows = []
    for m in (10, 20):
        for k, sigma in enumerate(SIGMAS):
            sh, sh10, st, st1, it, conv, rms = [], [], [], [], [], 0, []
            for t in range(trials):
                u, P, X = subsfm.scene_projective(15, m, slowly_varying=slow, noise_px=sigma,
                                                  seed=100000 * m + 1000 * k + t + (7 if slow else 0))
                r = subsfm.projective(u)
                sh.append(r.sigma_hat)
                sh10.append(subsfm.projective(u, max_iterations=10).sigma_hat)
                it.append(r.iterations)
                conv += r.converged
                rms.append(subsfm.euclidean_fit(r.X, X)[0] / 400.0 * 100.0)
                for steps, store in ((2, st), (1, st1)):
                    s = subsfm.ProjectiveStream(15, window=10, capacity=m, iterations_per_frame=steps)
                    for i in range(m):
                        s.add_frame(u[i])
                    store.append(s.sigma_hat)
            sh, st, st1, sh10 = np.array(sh), np.array(st), np.array(st1), np.array(sh10)
            if sigma > 0:
                ratio = "%.3f" % np.median(sh / sigma)
                sratio = "%.3f / %.3f" % (np.median(st1 / sigma), np.median(st / sigma))
                r10 = "%.3f" % np.median(sh10 / sigma)
                p90 = "%.3f" % np.percentile(sh / sigma, 90)
            else:
                ratio = "median %.1e px (max %.1e)" % (np.median(sh), sh.max())
                sratio = "%.1e / %.1e px" % (np.median(st1), np.median(st))
                r10 = "median %.1e px" % np.median(sh10)
                p90 = "-"
            rows.append([str(m), fmt(sigma), fmt(PAPER[slow][k]), fmt(np.mean(sh), 3), ratio, p90, r10, sratio,
                         "%d / %d / %d" % (np.median(it), np.percentile(it, 90), max(it)),
                         "%d%%" % round(100.0 * conv / trials), "%.2f" % np.median(rms)])
    headers = ["m", "sigma (px)", "paper sigma-hat", "ours: mean sigma-hat", "median sigma-hat / sigma",
               "90th pct ratio", "after 10 iterations: median ratio", "stream, window 10, 1 / 2 steps per image: median ratio", "iterations median / 90% / max",
               "converged", "Euclidean RMS (% of box)"]
    return common.markdown_table(headers, rows)


def drift_table(trials):
    """The relative depths as printed (no gauge fixing) against the balanced default,
    section 5.1, m = 10: sigma-hat / sigma after 5, 20 and 300 iterations."""
    rows = []
    for sigma in (1.0, 5.0):
        res = {}
        for depths in ("relative", "balanced"):
            for its in (5, 20, 300):
                v = []
                for t in range(trials):
                    u, _, _ = subsfm.scene_projective(15, 10, noise_px=sigma, seed=500000 + t)
                    v.append(subsfm.projective(u, max_iterations=its, depths=depths).sigma_hat / sigma)
                res[(depths, its)] = np.median(v)
        for depths in ("relative", "balanced"):
            rows.append([fmt(sigma), depths] + ["%.3f" % res[(depths, its)] for its in (5, 20, 300)])
    return common.markdown_table(["sigma (px)", "depths", "5 iterations", "20 iterations", "300 iterations"], rows)


def run_tables():
    trials = common.trials(200, 10)
    print("Batch solver with the default options (balanced depths, tolerance 1e-10 on the relative depth "
          "change, at most 200 iterations), n = 15 points, %d trials per cell. The stream column runs "
          "the recursive form (window 10) with the paper's (and the default) one depth/reconstruction "
          "step per new image, and with two. The paper "
          "prints one sigma-hat per sigma and reports 'less than 10 steps'.\n" % trials)
    print("### Table 1 (section 5.1: independent random views)\n")
    print(table(False, trials))
    print("\n### Table 2 (section 5.2: slowly varying parameters, about 2 degrees per image)\n")
    print(table(True, trials))
    dt = common.trials(50, 5)
    print("\n### Depth gauge: the iteration as printed drifts (section 5.1, m = 10, median sigma-hat / sigma "
          "over %d trials)\n" % dt)
    print(drift_table(dt))


def well_conditioned_seed(slow, m=30, first=1):
    """The first seed whose true invariant x6/z6 moves by less than 2% (median) when the
    true points move by 1 unit (0.25% of the box): an ill-conditioned invariant (z6 near
    0) says nothing about the reconstruction. Chosen from the truth alone."""
    rng = np.random.default_rng(0)
    seed = first
    while True:
        _, _, X = subsfm.scene_projective(15, m, slowly_varying=slow, seed=seed)
        v = subsfm.projective_invariant(X)
        moved = []
        for _ in range(20):
            Xp = X.copy()
            Xp[:3] += rng.normal(size=Xp[:3].shape)
            moved.append(abs(subsfm.projective_invariant(Xp) / v - 1))
        if np.median(moved) < 0.02:
            return seed, float(np.median(moved))
        seed += 1


def sequence_curves(slow, m=30, sigma=0.3, seed=5, steps=1):
    """Stream over m images: log10 proximity, sigma-hat, Euclidean RMS (% of the box) and
    the invariant after each image (Figs. 2-5)."""
    u, P, X = subsfm.scene_projective(15, m, slowly_varying=slow, noise_px=sigma, seed=seed)
    s = subsfm.ProjectiveStream(15, window=10, capacity=m, iterations_per_frame=steps)
    s.add_frame(u[0])
    rows = []
    for i in range(1, m):
        s.add_frame(u[i])
        rms = subsfm.euclidean_fit(s.X, X)[0] / 400.0 * 100.0
        rows.append((i + 1, np.log10(s.proximity), s.sigma_hat, rms, subsfm.projective_invariant(s.X)))
    return np.array(rows), subsfm.projective_invariant(X)


def run_figures():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    outdir = pathlib.Path(os.environ.get("SUBSFM_BENCH_FIGURES", HERE / "figures"))
    outdir.mkdir(parents=True, exist_ok=True)
    print("Recursive form (window 10, one step per image as in the paper and by default) over 30 images, sigma = 0.3 px, "
          "15 points, one scene each; the plots add two steps per image.\n")
    lines, notes = [], []
    for slow, (fa, fb) in ((False, (2, 3)), (True, (4, 5))):
        seed, cond = well_conditioned_seed(slow)
        notes.append("section 5.%d: seed %d (invariant moves %.2f%% for 1 unit of point noise)"
                     % (2 if slow else 1, seed, 100 * cond))
        c, inv_true = sequence_curves(slow, seed=seed)
        c3, _ = sequence_curves(slow, seed=seed, steps=2)

        def panel(axis, col, ylabel, ref=None):
            axis.plot(c[:, 0], c[:, col], "o-", ms=3, label="1 step per image (paper, default)")
            axis.plot(c3[:, 0], c3[:, col], "s--", ms=2, label="2 steps per image")
            if ref is not None:
                axis.axhline(ref, color="gray", lw=0.8)
            axis.set_xlabel("number of images")
            axis.set_ylabel(ylabel)

        for fig_no, cols in ((fa, ((1, "log10 proximity", None), (2, "sigma-hat (px)", 0.3))),
                             (fb, ((3, "Euclidean RMS (% of object)", None), (4, "invariant x6/z6", inv_true)))):
            fig, ax = plt.subplots(1, 2, figsize=(8, 3))
            for axis, (col, label, ref) in zip(ax, cols):
                panel(axis, col, label, ref)
            ax[0].legend(fontsize=7)
            fig.suptitle("Fig. %d (section 5.%d, sigma = 0.3 px, window 10)" % (fig_no, 2 if slow else 1))
            fig.tight_layout()
            fig.savefig(outdir / ("projective_fig%d.png" % fig_no), dpi=80)
            plt.close(fig)
        for row in c[[0, 4, 9, 19, len(c) - 1]]:
            lines.append(["5.2" if slow else "5.1", "%d" % row[0], "%.2f" % row[1], "%.3f" % row[2],
                          "%.2f" % row[3], "%.4f" % row[4], "%.4f" % inv_true])
    print(common.markdown_table(["set-up", "images", "log10 P", "sigma-hat (px)", "Euclidean RMS (% object)",
                                 "invariant", "true invariant"], lines))
    print("\nScenes: " + "; ".join(notes) + ".\n")
    print("PNG: bench/figures/projective_fig2.png ... projective_fig5.png")


def run_real():
    import datasets
    rows = []

    def one(name, w):
        r = subsfm.projective(w.u)
        Xt = w.X.T  # (4, n)
        rms = subsfm.euclidean_fit(r.X, Xt)[0]
        c = Xt[:3] / Xt[3]
        size = np.sqrt(np.mean(np.sum((c - c.mean(axis=1, keepdims=True)) ** 2, axis=0)))
        s = subsfm.ProjectiveStream(w.n_points, window=10, capacity=w.n_frames)
        for i in range(w.n_frames):
            s.add_frame(w.u[i])
        proj = np.einsum("irc,jc->ijr", w.P, w.X)
        res = proj[..., :2] / proj[..., 2:3] - w.u
        m_, n_ = w.n_frames, w.n_points
        d = 2 * m_ * n_ - 3 * n_ - 11 * m_ + 15
        gt = np.sqrt(np.sum(res ** 2) / d)
        rows.append([name, "%d-%d" % (w.frames[0], w.frames[-1]), str(w.n_points), "%.3f" % gt, "%.3f" % r.sigma_hat,
                     "%.3f" % s.sigma_hat, "%d%s" % (r.iterations, "" if r.converged else " (not conv.)"),
                     "%.3g" % rms, "%.2f%%" % (100 * rms / size)])

    try:
        dino = datasets.load("dinosaur")
        for nf in (3, 5, 8):
            wins = sorted(datasets.complete_windows(dino, nf, min_points=8), key=lambda t: -t[1])[:3]
            for start, _ in wins:
                one("dinosaur", datasets.window(dino, start, nf))
        house = datasets.load("model_house")
        for nf in (3, 5, 10):
            wins = sorted(datasets.complete_windows(house, nf, min_points=7), key=lambda t: -t[1])[:2]
            for start, _ in wins:
                one("model_house", datasets.window(house, start, nf))
    except FileNotFoundError as exc:
        print("real data not found: %s" % exc)
        return
    print("Batch solver with default options on windows with complete tracks (the most tracks for each "
          "window length); the stream column is the recursive form. Euclidean fit: M X = X_gt diag(gamma) "
          "against the points of the provided cameras (house: the given 3D points; dinosaur: DLT "
          "triangulation from the provided projective cameras), RMS in their units and relative to the "
          "rms radius of the point set.\n")
    print(common.markdown_table(["data", "frames", "points", "provided cameras: (41) of their residual (px)",
                                 "sigma-hat (px)", "stream sigma-hat (px)",
                                 "iterations", "fit RMS", "fit RMS / object size"], rows))


def run_scale():
    n, m = 5000, 36
    u, P, X = subsfm.scene_projective(n, m, noise_px=1.0, seed=1)
    size = subsfm.ffi.new("size_t *")
    subsfm.lib.subsfm_proj_workspace_size(size, m, n, subsfm.ffi.NULL)
    t = time.perf_counter()
    r = subsfm.projective(u)
    dt = time.perf_counter() - t
    ssz = subsfm.ffi.new("size_t *")
    subsfm.lib.subsfm_proj_stream_state_size(ssz, n, m)
    s = subsfm.ProjectiveStream(n, window=10, capacity=m)
    t = time.perf_counter()
    for i in range(m):
        s.add_frame(u[i])
    dts = time.perf_counter() - t
    print("n = %d points, m = %d images (section 5.1 set-up, sigma = 1 px), one core:\n" % (n, m))
    print(common.markdown_table(
        ["form", "time (s)", "iterations", "time per iteration (ms)", "memory (MB)", "bytes / (n m)", "sigma-hat (px)"],
        [["batch", "%.2f" % dt, str(r.iterations), "%.1f" % (1e3 * dt / r.iterations), "%.1f" % (size[0] / 1e6),
          "%.0f" % (size[0] / (n * m)), "%.3f" % r.sigma_hat],
         ["stream (36 frames, window 10)", "%.2f" % dts, "1 per frame", "%.1f per frame" % (1e3 * dts / m),
          "%.1f" % (ssz[0] / 1e6), "%.0f" % (ssz[0] / (n * m)), "%.3f" % s.sigma_hat]]))


def accel_table(trials):
    """Iterations of the batch solver without (acceleration=0) and with the
    default Anderson acceleration on the Tables 1-2 scenes (same seeds)."""
    head = ["set-up", "m", "sigma (px)", "plain: iterations median / 90% / max", "plain converged",
            "accelerated: iterations median / 90% / max", "accelerated converged",
            "sigma-hat accelerated / plain where both converged: median (min, max)"]
    rows = []
    for slow in (False, True):
        for m in (10, 20):
            for k, sigma in enumerate(SIGMAS):
                its = {0: [], 1: []}
                conv = {0: 0, 1: 0}
                sh = {0: [], 1: []}
                conv_each = {0: [], 1: []}
                for t in range(trials):
                    u, P, X = subsfm.scene_projective(15, m, slowly_varying=slow, noise_px=sigma,
                                                      seed=100000 * m + 1000 * k + t + (7 if slow else 0))
                    for key, r in ((0, subsfm.projective(u, acceleration=0)), (1, subsfm.projective(u))):
                        its[key].append(r.iterations)
                        conv[key] += r.converged
                        conv_each[key].append(bool(r.converged))
                        sh[key].append(r.sigma_hat)
                cells = []
                for key in (0, 1):
                    it = np.array(its[key])
                    cells += ["%d / %d / %d" % (np.median(it), np.percentile(it, 90), it.max()),
                              "%d%%" % round(100.0 * conv[key] / trials)]
                if sigma > 0:
                    # at the same fixed point only where both runs met the tolerance
                    both = np.array(conv_each[0]) & np.array(conv_each[1])
                    q = np.array(sh[1])[both] / np.array(sh[0])[both]
                    ratio = "%.4f (%.4f, %.4f), %d trials" % (np.median(q), q.min(), q.max(), both.sum())
                else:
                    ratio = "noise-free: max sigma-hat %.1e / %.1e px" % (max(sh[1]), max(sh[0]))
                rows.append(["5.2" if slow else "5.1", str(m), fmt(sigma)] + cells + [ratio])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def run_accel():
    trials = common.trials(50, 10)
    print("### Acceleration: iterations of the batch solver, plain and with Anderson acceleration "
          "(default, depth 5)\n")
    print("Default options otherwise (balanced depths, tolerance 1e-10 on the relative depth change, at "
          "most 200 iterations; rejected extrapolations count as iterations), n = 15 points, %d trials per "
          "cell, the scenes of Tables 1-2.\n" % trials)
    print(accel_table(trials))


def main(argv):
    parts = argv or ["tables", "figures", "real", "scale"]
    for p in parts:
        {"tables": run_tables, "figures": run_figures, "real": run_real, "scale": run_scale,
         "accel": run_accel}[p]()
        print()
        sys.stdout.flush()


if __name__ == "__main__":
    main(sys.argv[1:])
