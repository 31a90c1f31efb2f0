"""Calibrated refinement with missing observations (subsfm.refine(..., visible=mask)).

1. Table 1 scenes of paper 000 (20 points x 8 frames, tau 0.1-0.2, 90-degree field of
   view, f = 250 px, general motion): a random fraction of the observations of frames
   1.. is masked (the mask repaired so that every point is in some frame >= 1 and every
   frame >= 1 has 3 points) and their coordinates set to NaN. Refinement from the ground
   truth at 1 px (the papers' "optimal" baseline), mean errors in degrees over the trials
   and their ratio to the dense solve on the same scenes; and, noise-free, from a start
   2 degrees / 10% off: the largest final RMS over the observed entries.
2. Real windows (corridor, model house: ../shared/data, each frame with its own K, the
   mirrored world frames flipped, bench/datasets.py): nf consecutive frames, the dense
   solve on the tracks complete in the window against the masked solve on every track
   seen in frame 0 of the window and in at least one other frame (its observed entries
   only), both from the ground truth. Errors against the VGG ground truth.

    python bench/bench_refine_visible.py        (SUBSFM_BENCH_QUICK=1: 10 trials)
"""
import numpy as np

import common
import datasets
import subsfm

FRACTIONS = [0.0, 0.1, 0.2, 0.3, 0.5]


def repaired_mask(g, nf, np_, fraction):
    v = g.uniform(size=(nf, np_)) >= fraction
    v[0] = True
    for p in np.flatnonzero(v[1:].sum(axis=0) == 0):
        v[1 + g.integers(nf - 1), p] = True
    for i in range(1, nf):
        missing = np.flatnonzero(~v[i])
        need = max(0, 3 - int(v[i].sum()))
        v[i, g.choice(missing, need, replace=False)] = True
    return v


def perturbed(sc, g):
    R = sc.R.copy()
    for i in range(1, len(R)):
        w = np.deg2rad(2.0) * g.normal(size=3)
        R[i] = common.exp_so3(w) @ R[i]
    T = sc.T + 0.1 * np.linalg.norm(sc.T, axis=1, keepdims=True) * g.normal(size=sc.T.shape)
    T[0] = 0.0
    Z = sc.Z * (1 + 0.1 * g.normal(size=sc.Z.shape))
    return R, T, Z


def table1(trials):
    sums = {f: np.zeros(3) for f in FRACTIONS}
    worst_rms = {f: 0.0 for f in FRACTIONS}
    missing = {f: [] for f in FRACTIONS}
    for t in range(trials):
        g = np.random.default_rng(1000 + t)
        noisy = subsfm.scene_small_baseline(np=20, nf=8, tau=(0.1, 0.2), noise_px=1.0, seed=t + 1)
        clean = subsfm.scene_small_baseline(np=20, nf=8, tau=(0.1, 0.2), noise_px=0.0, seed=t + 1)
        R0, T0, Z0 = perturbed(clean, g)
        for f in FRACTIONS:
            v = repaired_mask(np.random.default_rng(5000 + t), 8, 20, f)
            missing[f].append(1.0 - v[1:].mean())
            xm = noisy.x.copy()
            xm[~v] = np.nan
            out = subsfm.refine(xm, noisy.R, noisy.T, Z=noisy.Z, visible=v)
            m = common.motion_errors(noisy.R, noisy.T, noisy.Z, out.R, out.T, out.Z)
            sums[f] += [m["rotation"], m["translation"], m["depth"]]
            xc = clean.x.copy()
            xc[~v] = np.nan
            oc = subsfm.refine(xc, R0, T0, Z=Z0, visible=v)
            worst_rms[f] = max(worst_rms[f], float(np.sqrt(oc.cost / (2 * oc.observed))) * 250.0)
    dense = sums[0.0] / trials
    rows = []
    for f in FRACTIONS:
        e = sums[f] / trials
        rows.append(["%.0f%% (%.1f%%)" % (100 * f, 100 * np.mean(missing[f])), e[0], e[1], e[2],
                     "%.2f / %.2f / %.2f" % tuple(e / dense), "%.1e" % worst_rms[f]])
    print("Table 1 scenes, 20 x 8, tau 0.1-0.2, 1 px, from the ground truth, %d trials:\n" % trials)
    print(common.markdown_table(["missing in frames 1.. (after repair)", "rotation deg",
                                 "translation deg", "depth deg", "ratio to dense",
                                 "noise-free max RMS px (perturbed start)"], rows))


def real_window(seq, s, nf):
    """x (nf, np, 2) normalised (NaN where unseen), mask, GT R, T, Z in the subsfm
    convention, for the tracks seen in frame s and in some other frame of the window."""
    f = np.arange(s, s + nf)
    seen = seq.seen[f]
    pts = np.flatnonzero(seen[0] & seen[1:].any(axis=0) & np.all(np.isfinite(seq.X), axis=1))
    v = seen[:, pts]
    u = seq.uv[f][:, pts]
    uh = np.concatenate([u, np.ones(u.shape[:2] + (1,))], axis=2)
    xh = np.einsum("fij,fpj->fpi", np.linalg.inv(seq.K[f]), uh)
    x = xh[..., :2] / xh[..., 2:3]
    R0, t0, C0 = seq.R[s], seq.t[s], seq.C[s]
    R = np.einsum("fij,kj->fik", seq.R[f], R0)
    T = (seq.C[f] - C0) @ R0.T
    R[0] = np.eye(3)
    T[0] = 0.0
    Z = (seq.X[pts] @ R0.T + t0)[:, 2]
    return x, v, R, T, Z


def real(nf):
    rows = []
    for name in ("corridor", "model_house"):
        seq = datasets.load(name)
        for s in range(seq.n_frames - nf + 1):
            x, v, R, T, Z = real_window(seq, s, nf)
            if v.shape[1] < 3 or (v[1:].sum(axis=1) < 3).any():
                continue
            fx = float(np.mean(seq.K[s:s + nf, 0, 0]))
            row = ["%s %d-%d" % (name, s, s + nf - 1)]
            try:
                w = datasets.window(seq, s, nf, min_points=4)
                d = subsfm.refine(w.x, w.R, w.T, Z=w.Z)
                md = common.motion_errors(w.R, w.T, w.Z, d.R, d.T)
                row += [w.n_points, md["rotation"], md["translation"],
                        np.sqrt(d.cost / (2 * d.observed)) * fx]
            except (ValueError, subsfm.Error):
                row += [0, "-", "-", "-"]
            try:
                o = subsfm.refine(x, R, T, Z=Z, visible=v)
                mm = common.motion_errors(R, T, Z, o.R, o.T)
                row += [v.shape[1], "%.0f%%" % (100 * (1 - v[1:].mean())), mm["rotation"],
                        mm["translation"], np.sqrt(o.cost / (2 * o.observed)) * fx]
            except subsfm.Error as e:
                row += [v.shape[1], "-", str(e), "-", "-"]
            rows.append(row)
    print("\nReal windows of %d frames, from the ground truth, errors against it (deg), RMS in "
          "px at the mean focal length:\n" % nf)
    print(common.markdown_table(["window", "complete tracks", "dense rot", "dense transl",
                                 "dense RMS px", "masked tracks", "missing", "masked rot",
                                 "masked transl", "masked RMS px"], rows))


def main():
    table1(common.trials(100, 10))
    if datasets.data_dir() is not None:
        real(5)


if __name__ == "__main__":
    main()
