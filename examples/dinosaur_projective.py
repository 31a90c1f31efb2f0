"""Projective structure and motion on real data: a window of the Oxford dinosaur
turntable sequence (36 uncalibrated images, $SUBSFM_DATA/dinosaur), with no initial
guess.

1. subsfm.projective (paper 001's iterative factorization) on the pixel tracks complete in
   the window: cameras P (m, 3, 4), points X (4, n), and sigma-hat, the back-projection
   error estimate (41) in pixels, with the proximity measure sigma_5(T);
2. subsfm.refine_projective (Levenberg-Marquardt on the re-projection error in pixels) from
   that answer: sigma-hat = sqrt(cost / d), d = 2mn - 3n - 11m + 15 the degrees of freedom;
3. for comparison, the same measure for the provided cameras on the same tracks, like for
   like: points triangulated (DLT) from the window's own views; and, for reference only,
   from every view of each track (up to 21, bench/datasets.py), which is not like for like
   (the provided cameras then answer for views outside the window).

    make lib && PYTHONPATH=bindings/python python examples/dinosaur_projective.py [--start 21 --frames 3]
"""
import argparse
import pathlib
import sys
import time

import numpy as np

import subsfm
import subsfm.io

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "bench"))
import datasets  # noqa: E402  (numpy-only loaders of the real data sets)


def reprojection_sigma_hat(u, P, X):
    """sqrt(sum of squared re-projection distances / d) of cameras P (m,3,4) and
    homogeneous points X (4,n) on the tracks u (m,n,2), pixels: (41) of paper 001."""
    m, n = u.shape[0], u.shape[1]
    h = np.einsum("mij,jn->mni", P, X)
    r = h[..., :2] / h[..., 2:3] - u
    return float(np.sqrt(np.sum(r * r) / (2 * m * n - 3 * n - 11 * m + 15)))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--start", type=int, default=21, help="first image of the window")
    ap.add_argument("--frames", type=int, default=3, help="images in the window")
    args = ap.parse_args()
    if datasets.data_dir() is None:
        sys.exit("no data folder: set SUBSFM_DATA to a folder holding the Oxford VGG data sets (bench/datasets.py names the files; without them the fixtures in tests/fixtures run: docs/examples.md)")
    w = datasets.window("dinosaur", args.start, args.frames, min_points=8)
    m, n = w.u.shape[0], w.u.shape[1]
    print("dinosaur images %d-%d: %d tracks complete in all %d images"
          % (args.start, args.start + m - 1, n, m))

    t0 = time.perf_counter()
    r = subsfm.projective(w.u)  # w.u: (m, n, 2) pixels
    t1 = time.perf_counter()
    print("projective factorization: %d iterations%s, %.0f ms"
          % (r.iterations, "" if r.converged else " (iteration limit: last iterate)",
             1e3 * (t1 - t0)))
    print("  sigma-hat (41)                    %.3f px" % r.sigma_hat)
    print("  proximity sigma_5(T) %.3g, sigma_5/sigma_4 %.3g" % (r.proximity, r.proximity_ratio))

    t0 = time.perf_counter()
    f = subsfm.refine_projective(w.u, r.P, r.X)
    t1 = time.perf_counter()
    d = 2 * m * n - 3 * n - 11 * m + 15
    print("refine_projective: %d iterations (%d accepted), stopped by %s, %.0f ms"
          % (f.iterations, f.accepted, f.termination, 1e3 * (t1 - t0)))
    print("  sigma-hat after refinement        %.3f px" % np.sqrt(f.cost / d))

    X_window = subsfm.io.triangulate(w.P, w.u)  # (4, n), DLT from the window's own views
    print("provided cameras, points from the window's views %.3f px (like for like)"
          % reprojection_sigma_hat(w.u, w.P, X_window))
    X_all = w.X.T  # (4, n) homogeneous, DLT from every view of each track
    print("provided cameras, points from all views of each track %.3f px (not like for like)"
          % reprojection_sigma_hat(w.u, w.P, X_all))


if __name__ == "__main__":
    main()
