"""Issue 13, small baseline: gross outlier tracks and missing entries.

Table A (outliers): Table 1 scenes (20 points x 8 frames, general motion, tau
0.1-0.2, 1 px), a fraction of the tracks made gross outliers: each outlier track
jumps at a frame j uniform in 1..nf-1 by a displacement of 5-50 px in a uniform
direction and keeps it in frames j..nf-1 (a tracker that latched onto another
corner). Columns: the plain solve on the clean scene (the reference), on the
clean scene's inlier tracks alone (what a perfect mask could give), the plain
solve on the corrupted one, the robust mode on it; mean errors (rotation,
translation, depth in degrees, depth over the true inliers), paper 000's 8-sigma
outlier trials left out; the mask's detection and false-alarm rates (the mask
of the default call: its outliers, or where it kept the all-track answer, its
suspects, SUBSFM_SB_STAGE_SUSPECTS); windows where the robust answer was
returned and, in brackets, where the robust stage ran but its answer did not
move the inliers' fit beyond their noise (the all-track answer kept).

Table B (missing entries): the same scenes with 50 points; tracks leave the
view: each track, with probability q, is lost from a frame j uniform in
1..nf-1 on (frame 0 sees every track), q set so that the given fraction of the
moving frames' entries is missing. Columns: the plain solve on the complete
scene, the solve on the complete tracks only, subsfm_sb_solve_visible; Zc is
the depth error over the complete tracks (Z over all: a track seen in frames 0
and 1 only has one small baseline, its depth is poorly fixed by any method).

Table C (--real): the real windows of bench/realwin.py with their incomplete
tracks added: the default call on the complete tracks against the visible solve
on every track seen in the window's first frame and another of its frames, and
the re-projection optimum of each track set started at the provided cameras
(subsfm.refine, least squares); medians and means of both errors per sequence
and on how many windows the added tracks move the error by more than 5% either
way (--rows: every window).

Table B2 (--peripheral): clean windows whose complete tracks are the central
ones and the others leave (forward motion): how often the auto mode's outlier
test sends them to the robust stage, and what that costs in accuracy.

    .venv/bin/python bench/bench_sb_tracks.py [trials]      (default 200)
    .venv/bin/python bench/bench_sb_tracks.py --clean [trials] (default 1000)
    .venv/bin/python bench/bench_sb_tracks.py --peripheral [trials] (default 100)
    .venv/bin/python bench/bench_sb_tracks.py --real [--rows]
"""
import sys
import time

import numpy as np

import common
import subsfm

F = 250.0  # pixels per normalised unit (Table 1)
COMPLETE_KW, VISIBLE_KW = {}, {}


def corrupt(x, frac, rng):
    """x with round(frac np) tracks jumping 5-50 px at a random frame; their mask."""
    nf, np_ = x.shape[:2]
    y = x.copy()
    out = np.zeros(np_, bool)
    k = int(round(frac * np_))
    for p in rng.choice(np_, k, replace=False):
        j = rng.integers(1, nf)
        ang = rng.uniform(0, 2 * np.pi)
        mag = rng.uniform(5.0, 50.0) / F
        y[j:, p, 0] += mag * np.cos(ang)
        y[j:, p, 1] += mag * np.sin(ang)
        out[p] = True
    return y, out


def drop(nf, np_, frac, rng):
    """Visibility (nf, np): tracks lost from a random frame on, frac of the moving entries."""
    vis = np.ones((nf, np_), np.uint8)
    mean_lost = nf / (2.0 * (nf - 1))  # mean of (nf - j) / (nf - 1), j uniform in 1..nf-1
    q = min(1.0, frac / mean_lost)
    for p in range(np_):
        if rng.uniform() < q:
            vis[rng.integers(1, nf):, p] = 0
    return vis


def errors(s, r, keep=None):
    keep = np.ones(len(s.Z), bool) if keep is None else keep
    return [subsfm.rotation_error_mean(s.R, r.R), subsfm.translation_error(s.T, r.T),
            subsfm.depth_error(s.Z[keep], r.Z[keep])]


def solve(x, **kw):
    try:
        return subsfm.small_baseline(x, **kw)
    except subsfm.Error:
        return None


def mean_errors(rows, width=3):
    e = np.array([r if r is not None else [np.inf] * width for r in rows])
    mask, count = subsfm.outliers(e)
    return e[~mask].mean(axis=0), count


def fmt(m):
    return "%.3f / %.3f / %.3f" % tuple(m)


def outlier_table(n):
    rows = []
    for frac in [0.0, 0.05, 0.10, 0.20, 0.30]:
        clean, plain, dflt, oracle = [], [], [], []
        found = total = false = inl_total = ran = kept = 0
        t_plain = t_dflt = 0.0
        for k in range(n):
            s = subsfm.scene_small_baseline(noise_px=1.0, seed=1000 + k)
            rng = np.random.default_rng(7000 + k)
            y, out = corrupt(s.x, frac, rng)
            keep = ~out
            r0 = solve(s.x, seed=k)
            clean.append(errors(s, r0, keep) if r0 is not None and r0.motion != "rotation" else None)
            ro = solve(s.x[:, keep], seed=k)
            oracle.append([subsfm.rotation_error_mean(s.R, ro.R), subsfm.translation_error(s.T, ro.T),
                           subsfm.depth_error(s.Z[keep], ro.Z)]
                          if ro is not None and ro.motion != "rotation" else None)
            t0 = time.process_time()
            r1 = solve(y, robust=False, seed=k)
            t_plain += time.process_time() - t0
            plain.append(errors(s, r1, keep) if r1 is not None and r1.motion != "rotation" else None)
            t0 = time.process_time()
            r2 = solve(y, seed=k)  # the default call: robust="auto"
            t_dflt += time.process_time() - t0
            if r2 is None or r2.motion == "rotation":
                dflt.append(None)
                continue
            ran += bool(r2.stages & subsfm.lib.SUBSFM_SB_STAGE_OUTLIERS)
            kept += bool(r2.stages & subsfm.lib.SUBSFM_SB_STAGE_SUSPECTS)
            dflt.append(errors(s, r2, keep))
            found += int(np.sum(out & ~r2.inliers))
            total += int(out.sum())
            false += int(np.sum(~out & ~r2.inliers))
            inl_total += int((~out).sum())
        mc, oc = mean_errors(clean)
        mp, op = mean_errors(plain)
        md, od = mean_errors(dflt)
        mo, _ = mean_errors(oracle)
        ratio = np.max(md / mc)
        rows.append(["%d%%" % round(100 * frac), fmt(mc), fmt(mo), fmt(mp), fmt(md), "%.2f" % ratio,
                     "%d / %d (%d)" % (ran, n, kept),
                     "%.1f%%" % (100.0 * found / total) if total else "-",
                     "%.2f%%" % (100.0 * false / inl_total), "%d / %d / %d" % (oc, op, od),
                     "%.2f / %.2f" % (1e3 * t_plain / n, 1e3 * t_dflt / n)])
    return common.markdown_table(
        ["outliers", "clean default R/T/Z (deg)", "clean, inlier tracks only", "corrupted, robust=off",
         "corrupted, default call", "default / clean (worst)", "robust answer returned (all-track kept)", "outliers found",
         "false alarms", "8-sigma trials left out", "ms off / default"], rows)


def clean_triggers(n):
    """Clean Table 1 scenes (1 px; general, planar, linear motion; 20 x 8 and 50 x 8):
    how often the default call's outlier test fires."""
    rows = []
    for motion in ("general", "planar", "linear"):
        for np_ in (20, 50):
            fired = failed = 0
            for k in range(n):
                s = subsfm.scene_small_baseline(np=np_, motion=motion, noise_px=1.0, seed=20000 + k)
                r = solve(s.x, seed=k)
                if r is None:
                    failed += 1
                    continue
                fired += bool(r.stages & subsfm.lib.SUBSFM_SB_STAGE_OUTLIERS)
            rows.append([motion, "%d x 8" % np_, n, fired, failed])
    return common.markdown_table(["motion", "window", "scenes", "robust answer returned", "solve failed"], rows)


def missing_table(n):
    rows = []
    for frac in [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]:
        full, comp, vis_rows = [], [], []
        for k in range(n):
            s = subsfm.scene_small_baseline(np=50, noise_px=1.0, seed=3000 + k)
            rng = np.random.default_rng(9000 + k)
            vis = drop(s.x.shape[0], s.x.shape[1], frac, rng)
            r0 = solve(s.x)
            full.append(errors(s, r0) if r0 is not None and r0.motion != "rotation" else None)
            c = np.all(vis == 1, axis=0)
            r1 = solve(s.x[:, c]) if c.sum() >= 8 else None
            if r1 is not None and r1.motion != "rotation":
                comp.append([subsfm.rotation_error_mean(s.R, r1.R),
                             subsfm.translation_error(s.T, r1.T), 0.0])
            else:
                comp.append(None)
            r2 = solve(s.x, visible=vis)
            if r2 is not None and r2.motion != "rotation":
                e = errors(s, r2)
                vis_rows.append(e + [subsfm.depth_error(s.Z[c], r2.Z[c]) if c.sum() else 0.0])
            else:
                vis_rows.append(None)
            full[-1] = full[-1] + [subsfm.depth_error(s.Z[c], r0.Z[c]) if c.sum() else 0.0] \
                if full[-1] is not None else None
        mf, of = mean_errors(full, 4)
        mc, oc = mean_errors(comp)
        mv, ov = mean_errors(vis_rows, 4)
        fails = sum(r is None for r in comp)
        rows.append(["%d%%" % round(100 * frac), fmt4(mf), "%.3f / %.3f (%d failed)" % (mc[0], mc[1], fails),
                     fmt4(mv), "%.2f / %.2f" % (mv[0] / mf[0], mv[1] / mf[1]),
                     "%d / %d / %d" % (of, oc, ov)])
    return common.markdown_table(
        ["missing", "complete scene R/T/Z/Zc (deg)", "complete tracks only R/T", "visible= (two-stage)",
         "visible / complete scene R, T", "8-sigma left out"], rows)


def leave_by_place(x0, keep, rng):
    """Visibility (nf, np): the `keep` tracks nearest the frame-0 image centre stay
    in view; every other track leaves from a frame j uniform in 1..nf-1 on (as
    under forward motion, where the peripheral tracks leave first)."""
    nf = x0.shape[0]
    vis = np.ones(x0.shape[:2], np.uint8)
    for p in np.argsort(np.linalg.norm(x0[0], axis=1))[keep:]:
        vis[rng.integers(1, nf):, p] = 0
    return vis


def peripheral_table(n):
    """Table B2: clean windows (1 px, general motion) whose complete tracks are the
    central ones: the default call with the mask (robust = AUTO) against
    robust = OFF (the two-stage answer) and the complete tracks alone."""
    rows = []
    for np_, keep in ((20, 8), (40, 10)):
        auto, off, comp, fired = [], [], [], 0
        for k in range(n):
            s = subsfm.scene_small_baseline(np=np_, noise_px=1.0, seed=5000 + k)
            vis = leave_by_place(s.x, keep, np.random.default_rng(11000 + k))
            ra, ro = solve(s.x, visible=vis), solve(s.x, visible=vis, robust=False)
            rc = solve(s.x[:, np.all(vis == 1, axis=0)])
            for out, r in ((auto, ra), (off, ro), (comp, rc)):
                out.append([subsfm.rotation_error_mean(s.R, r.R), subsfm.translation_error(s.T, r.T), 0.0]
                           if r is not None and r.motion != "rotation" else None)
            fired += ra is not None and bool(ra.stages & subsfm.lib.SUBSFM_SB_STAGE_OUTLIERS)
        (ma, oa), (mo, oo), (mc, oc) = mean_errors(auto), mean_errors(off), mean_errors(comp)
        rows.append(["%d x 8, %d complete" % (np_, keep), n, "%d / %d" % (fired, n),
                     "%.3f / %.3f" % tuple(ma[:2]), "%.3f / %.3f" % tuple(mo[:2]), "%.3f / %.3f" % tuple(mc[:2]),
                     "%d / %d / %d" % (oa, oo, oc)])
    return common.markdown_table(
        ["window", "scenes", "robust answer returned", "default call (auto) R / T (deg)",
         "robust = off (two-stage)", "complete tracks only", "8-sigma left out"], rows)


def fmt4(m):
    return "%.3f / %.3f / %.2f / %.3f" % tuple(m)


def optimum(x, R, T, Z, vis=None):
    """The re-projection optimum of the track set (least squares over every
    observed entry, subsfm.refine to the exact minimum: uncertainty_tolerance 0)
    started at the provided cameras and points;
    None when the refinement fails."""
    try:
        return subsfm.refine(x, R, T, Z=Z, visible=vis, max_iterations=200, uncertainty_tolerance=0.0)
    except subsfm.Error:
        return None


def real_window_errors():
    """Every window of bench/realwin.py (corridor and model house, 3-6 frames, >= 8
    complete tracks): the default solve on the complete tracks, and
    subsfm_sb_solve_visible on every track seen in the window's first frame and
    another of its frames; beside each, the re-projection optimum of the same
    track set started at the provided cameras. Errors (rotation, translation
    direction per frame, degrees) against the provided cameras; 90 for a failed
    solve. Yields (sequence, label, n complete, n counted, errors (4, 2):
    complete, incomplete added, their optima; robust stage bits)."""
    import datasets
    for name in ("corridor", "model_house"):
        seq = datasets.load(name)
        for nf in (3, 4, 5, 6):
            for start, _ in datasets.complete_windows(seq, nf, min_points=8):
                f = np.arange(start, start + nf)
                seen = seq.seen[f]
                pts = np.flatnonzero(seen[0] & (seen[1:].sum(axis=0) >= 1))
                wc = datasets.window(seq, start, nf)
                wv = datasets.Window(seq, start, nf, pts)
                vis = seen[:, pts].astype(np.uint8)
                xv = np.where(vis[:, :, None] == 1, wv.x, 0.0)
                rc, rv = solve(wc.x, **COMPLETE_KW), solve(xv, visible=vis, **VISIBLE_KW)
                oc = optimum(wc.x, wc.R, wc.T, wc.Z)
                ov = optimum(xv, wv.R, wv.T, wv.Z, vis)
                e = []
                for r in (rc, rv, oc, ov):
                    m = common.motion_errors(wc.R, wc.T, wc.Z, r.R, r.T) if r is not None else None
                    e.append((min(m["rotation"], 90.0), min(m["translation_per_frame"], 90.0))
                             if m is not None else (90.0, 90.0))
                robust = [bool(r.stages & subsfm.lib.SUBSFM_SB_STAGE_OUTLIERS) if r is not None else None
                          for r in (rc, rv)]
                yield name, "%d-%d" % (start, start + nf - 1), wc.n_points, len(pts), np.array(e), robust


def paired(a, b):
    """'closer / further': windows where b is below a / 1.05 and above 1.05 a (+1e-6 deg)."""
    return "%d / %d" % (int(np.sum(b * AT < a - 1e-6)), int(np.sum(b > AT * a + 1e-6)))


AT = 1.05


def real_windows(rows=False):
    """Table C: per sequence the medians and means of both errors, complete
    tracks only against incomplete tracks added, for the default call and for
    the re-projection optimum of each track set; and on how many windows the
    incomplete tracks bring the answer closer to / further from the provided
    cameras by more than 5%."""
    import datasets
    if datasets.data_dir() is None:
        return "(no data: real windows skipped)"
    data = list(real_window_errors())
    out, per = [], []
    for name in ("corridor", "model_house"):
        d = [r for r in data if r[0] == name]
        e = np.array([r[4] for r in d])  # (windows, 4, 2)
        nc = int(np.median([r[2] for r in d]))
        nv = int(np.median([r[3] for r in d]))
        for k, what in ((0, "default call"), (2, "optimum from the provided cameras")):
            c, v = e[:, k], e[:, k + 1]
            out.append([name, what, len(d), "%d / %d" % (nc, nv),
                        "%.3f / %.3f" % tuple(np.median(c, axis=0)), "%.3f / %.3f" % tuple(np.median(v, axis=0)),
                        "%.3f / %.3f" % tuple(np.mean(c, axis=0)), "%.3f / %.3f" % tuple(np.mean(v, axis=0)),
                        paired(c[:, 0], v[:, 0]), paired(c[:, 1], v[:, 1])])
        for r in d:
            per.append([name, r[1], "%d / %d" % (r[2], r[3])] +
                       ["%.3f / %.3f" % tuple(r[4][k]) for k in range(4)] +
                       ["%s / %s" % tuple("-" if b is None else "yes" if b else "no" for b in r[5])])
    text = common.markdown_table(
        ["sequence", "solve", "windows", "median tracks complete / counted",
         "complete only: median R / T (deg)", "incomplete added: median R / T",
         "complete only: mean R / T", "incomplete added: mean R / T",
         "R: closer / further (1.05x)", "T: closer / further"], out)
    if rows:
        text += "\n\n" + common.markdown_table(
            ["sequence", "frames", "tracks complete / counted", "complete only R / T",
             "incomplete added R / T", "optimum, complete", "optimum, incomplete added",
             "robust stage: complete / added"], per)
    return text


def main(argv):
    if len(argv) > 1 and argv[1] == "--real":
        print("## Real windows with incomplete tracks\n")
        print(real_windows(rows="--rows" in argv))
        return
    if len(argv) > 1 and argv[1] == "--peripheral":
        n = int(argv[2]) if len(argv) > 2 else common.trials(100, 10)
        print("## Central complete tracks, peripheral ones leaving (%d scenes per row)\n" % n)
        print(peripheral_table(n))
        return
    if len(argv) > 1 and argv[1] == "--clean":
        n = int(argv[2]) if len(argv) > 2 else common.trials(1000, 20)
        print("## The outlier test on clean windows (%d scenes per row)\n" % n)
        print(clean_triggers(n))
        return
    n = int(argv[1]) if len(argv) > 1 else common.trials(200, 10)
    print("## Outlier tracks (20 x 8, general, tau 0.1-0.2, 1 px; %d scenes per row)\n" % n)
    print(outlier_table(n))
    print("\n## Missing entries (50 x 8, general, tau 0.1-0.2, 1 px; %d scenes per row)\n" % n)
    print(missing_table(n))


if __name__ == "__main__":
    main(sys.argv)
