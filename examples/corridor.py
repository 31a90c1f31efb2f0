"""Small-baseline SfM on real data: the VGG corridor sequence (a camera moving forward
down a corridor, 11 frames, $SUBSFM_DATA/corridor), in windows of 3 to 6 consecutive
frames.

For each window: the tracks complete in it, each frame normalised with its own K (from
the provided cameras, bench/datasets.py), subsfm.small_baseline with motion="auto", and
the paper-000 error measures against the provided ground truth (degrees): rotation (mean
over frames 1..nf-1), translation (the stacked T, scale-free) and depth.

The solver's own residual (RMS re-projection distance, pixels) tells a good answer from a
bad one without any ground truth: the provided cameras leave 0.55 px, a converged window
about 0.4-0.6 px; an answer above --max-residual-px is marked REJECT, as a robot would
discard it.

    make lib && PYTHONPATH=bindings/python python examples/corridor.py [--noise-px S]

--noise-px: the tracker's noise per coordinate in pixels, if known; it sets noise_sigma
(pixels / focal length) for the motion-type detection, which otherwise estimates the noise
(from 5 frames on) or uses the paper's ratio rule (3-4 frames)."""
import argparse
import pathlib
import sys
import time

import numpy as np

import subsfm

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "bench"))
import datasets  # noqa: E402  (numpy-only loaders of the real data sets)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--noise-px", type=float, default=None)
    ap.add_argument("--max-residual-px", type=float, default=1.0)
    ap.add_argument("--frames", type=int, nargs="*", default=[3, 4, 5, 6])
    args = ap.parse_args()
    if datasets.data_dir() is None:
        sys.exit("no data folder: set SUBSFM_DATA to a folder holding the Oxford VGG data sets (bench/datasets.py names the files; without them the fixtures in tests/fixtures run: docs/examples.md)")
    seq = datasets.load("corridor")
    print("%s, ground-truth reprojection RMS %.3f px" % (seq, seq.reprojection_rms()))
    print()
    print("| frames | points | tau | motion | iterations | residual px | rotation | "
          "translation | depth | ms | check |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for nf in args.frames:
        for start, count in datasets.complete_windows(seq, nf, min_points=8):
            w = datasets.window(seq, start, nf)
            focal = float(np.mean(w.K[:, 0, 0]))  # pixels per normalised unit
            sigma = None if args.noise_px is None else args.noise_px / focal
            label = "| %d-%d | %d | %.3f |" % (start, start + nf - 1, count, w.tau)
            t0 = time.perf_counter()
            try:
                r = subsfm.small_baseline(w.x, motion="auto", noise_sigma=sigma)
            except subsfm.Error as exc:  # e.g. a point near the focus of expansion
                print(label, "- | - | - | - | - | - | - | error %d: %s |" % (exc.status, exc.text))
                continue
            ms = 1e3 * (time.perf_counter() - t0)
            res_px = r.residual * focal
            if r.motion == "rotation":  # T and Z are placeholders
                errors = "%.4f | - | -" % subsfm.rotation_error_mean(w.R, r.R)
            else:
                errors = "%.4f | %.3f | %.3f" % (subsfm.rotation_error_mean(w.R, r.R),
                                                 subsfm.translation_error(w.T, r.T),
                                                 subsfm.depth_error(w.Z, r.Z))
            check = "ok" if res_px <= args.max_residual_px else "REJECT (residual)"
            print(label, "%s | %d%s | %.3f | %s | %.0f | %s |"
                  % (r.motion, r.iterations, "" if r.converged else " (limit)", res_px, errors,
                     ms, check))
    print()
    print("errors in degrees against the provided cameras; residual over frames 1..nf-1")


if __name__ == "__main__":
    main()
