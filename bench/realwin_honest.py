"""The honest report of the default solve (issue 11 item 4): the four classes of windows on
which the paper's detection path had returned OK with a wrong answer, re-measured through
the default call (robust = AUTO), with robust=False, and with the true noise level given
(noise_sigma = 1 px: the misfit test can then qualify an answer).

    python bench/realwin_honest.py [--seeds N]

Classes (subsfm.scene_small_baseline, 20 points, 500 px image at f = 250 px, general motion
unless stated):
  tiny    tau 0.001-0.002, 1 px, 8 frames: the translation is below the noise, ROTATION_ONLY
          is due; "wrong" = OK with the translation > 10 deg off.
  scaled  tau 0.2-0.5, 1 px, 8 frames, the normalised coordinates multiplied by 0.5 or 2 (a
          focal length wrong by that factor); "wrong" = OK with the translation > 10 deg off
          (beside the correctly scaled window's error: the limit of what a residual can tell).
  wide    noise-free, 8 x 20, tau 0.5-0.9, general / planar / linear; "wrong" = OK with
          rotation > 1e-6 or translation > 1e-4 deg off, or another motion type.
  line    3-D points on one line (nf 3, 4, 8; 10 and 20 points; 0 and 1 px, 4 lines per
          variant): DEGENERATE is due; "wrong" = any status >= 0.
Columns: windows, statuses (OK / ROTATION_ONLY / NOT_CONVERGED / an error), the wrong ones
among the OK answers, the median translation error of the OK answers (deg) and their median
residual (report.residual in pixels at the true focal length: about the noise when the fit
is as good as the truth's).
"""
import argparse
import time

import numpy as np

import common
import subsfm

F = 250.0


def outcome(x, **kw):
    try:
        r = subsfm.small_baseline(x, **kw)
        return r.status, r
    except subsfm.Error as exc:
        return exc.status, None


def translation_error(s, r):
    return common.motion_errors(s.R, s.T, s.Z, r.R, r.T)["translation"]


def rotation_error(s, r):
    return common.motion_errors(s.R, s.T, s.Z, r.R, r.T)["rotation"]


def tally(results):
    """results: list of (status, wrong, tr_err or nan, residual px or nan)."""
    st = [r[0] for r in results]
    ok = [r[2] for r in results if r[0] == 0 and np.isfinite(r[2])]
    res = [r[3] for r in results if r[0] == 0 and np.isfinite(r[3])]
    return ["%d" % len(results), "%d / %d / %d / %d" % (st.count(0), st.count(1), st.count(2),
                                                        sum(1 for s in st if s < 0)),
            "%d" % sum(1 for r in results if r[0] == 0 and r[1]),
            "%.3g" % np.median(ok) if ok else "-", "%.3g" % np.median(res) if res else "-"]


def generated(seeds, kw, wrong, factor=1.0, **scene):
    """The default call on scene_small_baseline(nf=8, np=20, **scene) windows, coordinates
    times factor; wrong(s, r) judges an OK answer."""
    out = []
    if "noise_sigma" in kw:   # 1 px through the caller's (wrong) focal length f / factor
        kw = dict(kw, noise_sigma=kw["noise_sigma"] * factor)
    for seed in range(seeds):
        s = subsfm.scene_small_baseline(nf=8, np=20, seed=seed, **scene)
        st, r = outcome(np.ascontiguousarray(s.x * factor), **kw)
        e = translation_error(s, r) if st == 0 else np.nan
        out.append((st, st == 0 and wrong(s, r, e), e, r.residual * F / factor if st == 0 else np.nan))
    return out


def tiny(seeds, kw):
    return generated(seeds, kw, lambda s, r, e: e > 10.0, motion="general", tau=(0.001, 0.002),
                     noise_px=1.0)


def scaled(seeds, factor, kw):
    return generated(seeds, kw, lambda s, r, e: e > 10.0, factor, motion="general",
                     tau=(0.2, 0.5), noise_px=1.0)


def wide(seeds, motion, kw):
    return generated(seeds, kw, lambda s, r, e: rotation_error(s, r) > 1e-6 or e > 1e-4 or
                     r.motion != motion, motion=motion, tau=(0.5, 0.9), noise_px=0.0)


def line_window(nf, npts, noise_px, seed):
    rng = np.random.default_rng(seed)
    base = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(2.0, 4.0)])
    d = rng.normal(size=3)
    d /= np.linalg.norm(d)
    X = base + np.outer(np.linspace(-1.0, 1.0, npts), d)
    R = np.empty((nf, 3, 3))
    T = np.zeros((nf, 3))
    x = np.empty((nf, npts, 2))
    for i in range(nf):
        w = rng.normal(size=3) * 0.02 * i
        th = np.linalg.norm(w)
        K = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
        R[i] = np.eye(3) if th == 0 else (np.eye(3) + np.sin(th) / th * K +
                                           (1 - np.cos(th)) / th ** 2 * K @ K)
        if i:
            T[i] = rng.normal(size=3) * 0.15
        y = (X - T[i]) @ R[i].T
        x[i] = y[:, :2] / y[:, 2:]
    x += rng.normal(size=x.shape) * noise_px / F
    return x, R


def line(kw, rotations):
    """Collinear windows; rotations collects the rotation error of ROTATION_ONLY answers."""
    out = []
    for nf in (3, 4, 8):
        for npts in (10, 20):
            for noise in (0.0, 1.0):
                for seed in range(4):
                    x, R = line_window(nf, npts, noise, 100 * nf + 10 * npts + seed)
                    st, r = outcome(x, **kw)
                    if st == 1:
                        rotations.append(subsfm.rotation_error_mean(R, r.R))
                    out.append((st, st >= 0, np.nan, np.nan))
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=common.trials(100, 20))
    args = ap.parse_args()
    t0 = time.perf_counter()
    rows = []
    for label, kw in (("default (robust auto)", {}), ("robust off", {"robust": False}),
                      ("noise_sigma = 1 px", {"noise_sigma": 1.0 / F})):
        rows.append(["tiny translation, tau 0.001-0.002, 1 px", label] + tally(tiny(args.seeds, kw)))
        for f in (0.5, 2.0):
            rows.append(["coordinates x %.1f (focal length wrong), tau 0.2-0.5" % f, label]
                        + tally(scaled(args.seeds, f, kw)))
        rows.append(["coordinates x 1.0 (the same windows)", label] + tally(scaled(args.seeds, 1.0, kw)))
        for m in ("general", "planar", "linear"):
            rows.append(["noise-free 8 x 20 %s, tau 0.5-0.9" % m, label] + tally(wide(args.seeds, m, kw)))
        rot = []
        rows.append(["collinear 3-D points (48 variants)", label] + tally(line(kw, rot)))
        if rot:
            print("%s: ROTATION_ONLY on collinear points, rotation errors (deg): %s"
                  % (label, " ".join("%.3g" % v for v in rot)))
    print(common.markdown_table(["class", "call", "windows", "OK / ROTATION_ONLY / NOT_CONVERGED / error",
                                 "OK and wrong", "median translation error of the OK (deg)",
                                 "median residual of the OK (px, true scale)"], rows))
    print("\n(%.0f s)" % (time.perf_counter() - t0))


if __name__ == "__main__":
    main()
