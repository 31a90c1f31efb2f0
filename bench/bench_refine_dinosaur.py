"""Projective refinement of the whole dinosaur sequence with its visibility mask
(subsfm.refine_projective(u, P, X, visible=seen): subsfm_refine_projective_solve_visible).

The dinosaur (Oxford VGG, ../shared/data/dinosaur, bench/datasets.py): 36 images,
4,983 tracks, 16,432 observations, no track seen in every image. Start: the provided
cameras and the points triangulated from the same observations by DLT (the start RMS is
the provided cameras' RMS, INDEX.md: 1.76 px); the refinement minimises the re-projection
error over every observed entry. Prints, for the plain and a Huber (2 px) loss: the start
and final RMS over the observations (and the median residual), iterations, why it stopped,
and the time of the call (median of the runs, CPU seconds of the process and wall).

    python bench/bench_refine_dinosaur.py       (SUBSFM_BENCH_QUICK=1: one run each)
"""
import os
import time

import numpy as np

import datasets
import subsfm


def residuals(P, X, uv, seen):
    """Pixel distances of every observed entry under P X."""
    out = []
    for i in range(P.shape[0]):
        j = seen[i]
        y = P[i] @ X[:, j]
        out.append(np.hypot(y[0] / y[2] - uv[i, j, 0], y[1] / y[2] - uv[i, j, 1]))
    return np.concatenate(out)


def timed(fn, runs):
    cpu, wall, out = [], [], None
    for _ in range(runs):
        c0, w0 = time.process_time(), time.perf_counter()
        out = fn()
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
    return out, float(np.median(cpu)), float(np.median(wall))


def main():
    runs = 1 if os.environ.get("SUBSFM_BENCH_QUICK") else 5
    seq = datasets.load("dinosaur")
    keep = seq.seen.sum(axis=0) >= 2
    seen = seq.seen[:, keep]
    uv = seq.uv[:, keep]
    X = np.vstack([seq.X[keep].T, np.ones((1, int(keep.sum())))])
    P = seq.P
    m, n = seen.shape
    print("Dinosaur: %d images, %d tracks seen in >= 2 images (of %d), %d observations "
          "(%.1f%% of the %d x %d table); start: the provided cameras, DLT points.\n"
          % (m, n, seq.n_points, int(seen.sum()), 100.0 * seen.mean(), m, n))
    r0 = residuals(P, X, uv, seen)
    print("| loss | start RMS px | final RMS px | final median px | iterations | stopped | "
          "CPU s (median of %d) | wall s | ms / iteration |" % runs)
    print("|---|---|---|---|---|---|---|---|---|")
    for loss, scale in (("none", 1.0), ("huber", 2.0)):
        res, cpu, wall = timed(lambda: subsfm.refine_projective(
            uv, P, X, visible=seen, loss=loss, loss_scale_px=scale, max_iterations=200), runs)
        r1 = residuals(res.P, res.X, uv, seen)
        print("| %s | %.4f | %.4f | %.4f | %d | %s | %.3f | %.3f | %.1f |"
              % (loss if loss == "none" else "%s %g px" % (loss, scale),
                 np.sqrt(np.mean(r0 ** 2)), np.sqrt(np.mean(r1 ** 2)), np.median(r1),
                 res.iterations, res.termination, cpu, wall,
                 1e3 * cpu / max(res.iterations, 1)))


if __name__ == "__main__":
    main()
