"""The whole dinosaur sequence (36 images, 4983 tracks, 16432 observations, no
track in every image) reconstructed projectively from its tracks alone
(issue 13): subsfm.projective(u, visible=) on the tracks seen in >= k images,
every track triangulated (DLT) with those cameras, the masked projective
refinement (Huber 2 px, then least squares), then the tracks still worse than
3 px re-triangulated with the refined cameras and refined again (up to 5 rounds). Compared with
the provided cameras (points triangulated from the same observations) refined
the same way, over a grid of starts (k, factorization iterations).

    .venv-bench/bin/python bench/bench_projective_dinosaur.py [default]

`chain`: the library's chain for incomplete tracks, subsfm.reconstruct_projective
(subsfm_proj_reconstruct_visible): its final RMS and CPU time for the sequence in
its own order and with the images in other orders (rolled by 6, 12, ..., 30, and
reversed: the same data, another first image), against the best cost from the
provided cameras (every track triangulated optimally, then the least-squares
refinement).
`default`: the chain the docs measured before subsfm_proj_reconstruct_visible:
subsfm.projective(u, visible=) on every track, then one refinement.
`orders`: start orders for the library's chain (factorization, then one masked
least-squares refinement of every track, 500 iterations): the tracks seen in >= 3
images factorized, the 2-view tracks triangulated (DLT) with its cameras, with and
without a refinement of the >= 3-view subset first (least squares or Huber 2 px).

Needs subsfm.refine_projective(..., visible=) (the refine helper's
subsfm_refine_projective_solve_visible); without it prints what is missing."""
import sys
import time

import numpy as np

import datasets
import subsfm


def reprojection(P, X, uv, seen):
    x = np.einsum("mij,jn->mni", P, X)
    with np.errstate(divide="ignore", invalid="ignore"):
        e = np.sqrt(np.sum((x[..., :2] / x[..., 2:3] - uv) ** 2, -1))
    e[~seen] = 0.0
    return e


def rms(P, X, uv, seen):
    e = reprojection(P, X, uv, seen)[seen]
    return float(np.sqrt(np.mean(e ** 2))), float(np.median(e))


def triangulate(P, uv, seen):
    """Linear (DLT) triangulation of every track from its observations."""
    X = np.zeros((4, seen.shape[1]))
    for j in range(seen.shape[1]):
        i = np.nonzero(seen[:, j])[0]
        A = np.concatenate([uv[i, j, 0:1] * P[i, 2] - P[i, 0], uv[i, j, 1:2] * P[i, 2] - P[i, 1]])
        A /= np.linalg.norm(A, axis=1, keepdims=True)
        X[:, j] = np.linalg.svd(A)[2][-1]
    return X


def refine_all(P, X, u0, seen, polish=True):
    """Huber then least-squares refinement, then up to 5 rounds of
    re-triangulating the tracks still above 3 px with the refined cameras and
    refining again (while the cost falls by more than 0.1%)."""
    h = subsfm.refine_projective(u0, P, X, visible=seen, loss="huber", loss_scale_px=2.0, max_iterations=200)
    f = subsfm.refine_projective(u0, h.P, h.X, visible=seen, max_iterations=500)
    bad = 0
    for _ in range(5 if polish else 0):
        worst = reprojection(f.P, f.X, u0, seen).max(0)
        if not (worst > 3.0).any():
            break
        bad += int((worst > 3.0).sum())
        Xn = f.X.copy()
        Xn[:, worst > 3.0] = triangulate(f.P, u0, seen)[:, worst > 3.0]
        g = subsfm.refine_projective(u0, f.P, Xn, visible=seen, max_iterations=500)
        if not g.cost < 0.999 * f.cost:
            f = g if g.cost < f.cost else f
            break
        f = g
    return f, bad


def ours(s, u0, k, iterations):
    keep = s.seen.sum(0) >= k
    vis = s.seen & keep[None, :]
    t0 = time.process_time()
    r = subsfm.projective(s.uv[:, keep], visible=vis[:, keep], max_iterations=iterations)
    t1 = time.process_time()
    X = triangulate(r.P, u0, s.seen)
    start = rms(r.P, X, u0, s.seen)
    f, bad = refine_all(r.P, X, u0, s.seen)
    t2 = time.process_time()
    return dict(tracks=int(keep.sum()), fact_s=t1 - t0, total_s=t2 - t0, start=start, final=rms(f.P, f.X, u0, s.seen),
                cost=float(np.sum(reprojection(f.P, f.X, u0, s.seen) ** 2)), polished=bad, iterations=r.iterations)


def library_default():
    """The library's own chain with default options: subsfm.projective(u, visible=) on every
    track, then one masked least-squares refinement (no Huber stage, no re-triangulation)."""
    s = datasets.load("dinosaur")
    u0 = np.where(s.seen[..., None], s.uv, 0.0)
    t0 = time.process_time()
    r = subsfm.projective(s.uv, visible=s.seen)
    t1 = time.process_time()
    start = rms(r.P, r.X, u0, s.seen)
    f = subsfm.refine_projective(u0, r.P, r.X, visible=s.seen, max_iterations=500)
    t2 = time.process_time()
    final = rms(f.P, f.X, u0, s.seen)
    print("Library default chain: factorization %.2f s CPU (%d iterations, converged %s), start RMS %.3f / "
          "median %.3f px, refined RMS %.4f / median %.4f px, refinement %.1f s, whole chain %.1f s"
          % (t1 - t0, r.iterations, r.converged, start[0], start[1], final[0], final[1], t2 - t1, t2 - t0))
    return 0


def start_order(s, u0, iterations, core_refine):
    """One start order: the factorization of the tracks seen in >= 3 images
    (`iterations`), optionally a masked refinement of those tracks alone
    (core_refine: None, "ls" or "huber", 100 iterations), every other track
    triangulated (DLT) with those cameras, then the library chain's one
    least-squares refinement of every track (500 iterations)."""
    keep = s.seen.sum(0) >= 3
    vis = s.seen & keep[None, :]
    t0 = time.process_time()
    r = subsfm.projective(s.uv[:, keep], visible=vis[:, keep], max_iterations=iterations)
    P, Xk = r.P, r.X
    if core_refine is not None:
        kw = dict(loss="huber", loss_scale_px=2.0) if core_refine == "huber" else {}
        c = subsfm.refine_projective(u0[:, keep], P, Xk, visible=vis[:, keep], max_iterations=100, **kw)
        P, Xk = c.P, c.X
    X = triangulate(P, u0, s.seen)
    X[:, keep] = Xk
    start = rms(P, X, u0, s.seen)
    try:
        f = subsfm.refine_projective(u0, P, X, visible=s.seen, max_iterations=500)
        final = rms(f.P, f.X, u0, s.seen)
    except subsfm.Error as e:
        final = (np.nan, np.nan)
        print("  (final refinement: %s)" % e)
    return start, final, time.process_time() - t0


def start_orders():
    s = datasets.load("dinosaur")
    u0 = np.where(s.seen[..., None], s.uv, 0.0)
    print("| factorization iterations | refinement of the >= 3-view tracks first | start RMS / median (px) | "
          "final RMS / median (px) | CPU (s) |")
    print("|---|---|---|---|---|")
    for iterations in (100, 200):
        for core in (None, "ls", "huber"):
            st, fi, t = start_order(s, u0, iterations, core)
            print("| %d | %s | %.3f / %.3f | %.4f / %.4f | %.1f |" % (iterations, core or "none", st[0], st[1], fi[0],
                                                                    fi[1], t), flush=True)
    return 0


def library_chain():
    """subsfm.reconstruct_projective on the sequence in several image orders."""
    s = datasets.load("dinosaur")
    u0 = np.where(s.seen[..., None], s.uv, 0.0)
    m = s.seen.shape[0]
    t0 = time.process_time()
    Xg, _ = subsfm.triangulate_projective(u0, s.P, visible=s.seen)
    g = subsfm.refine_projective(u0, s.P, Xg, visible=s.seen, max_iterations=500)
    best = rms(g.P, g.X, u0, s.seen)
    print("Best cost from the provided cameras (optimal triangulation, then least squares): RMS %.4f / median "
          "%.4f px (%.1f s CPU)" % (best[0], best[1], time.process_time() - t0))
    print()
    print("| image order | start RMS (px) | final RMS / median (px) | final / best | within 2% | refinement "
          "iterations | converged | CPU (s) |")
    print("|---|---|---|---|---|---|---|---|")
    orders = [("as given", np.arange(m))] + [("rolled by %d" % k, np.roll(np.arange(m), -k)) for k in range(6, m, 6)]
    orders.append(("reversed", np.arange(m)[::-1]))
    reach = 0
    for name, perm in orders:
        t0 = time.process_time()
        r = subsfm.reconstruct_projective(s.uv[perm], s.seen[perm])
        t = time.process_time() - t0
        fin = rms(r.P, r.X, u0[perm], s.seen[perm])
        start = np.sqrt(r.initial_cost / s.seen.sum())
        ok = fin[0] <= 1.02 * best[0]
        reach += ok
        print("| %s | %.3f | %.4f / %.4f | %.4f | %s | %d | %s | %.1f |" % (name, start, fin[0], fin[1], fin[0] / best[0],
                                                                           "yes" if ok else "no", r.iterations,
                                                                           r.converged, t), flush=True)
    print()
    print("The chain within 2%% of the best RMS in %d of %d orders." % (reach, len(orders)))
    return 0


def main():
    if sys.argv[1:] == ["chain"]:
        return library_chain()
    if sys.argv[1:] == ["default"]:
        return library_default()
    if sys.argv[1:] == ["orders"]:
        return start_orders()
    import inspect
    if "visible" not in inspect.signature(subsfm.refine_projective).parameters:
        print("subsfm.refine_projective(visible=) is not in this build: the masked projective refinement "
              "(subsfm_refine_projective_solve_visible) has not landed; nothing measured.")
        return 0
    s = datasets.load("dinosaur")
    u0 = np.where(s.seen[..., None], s.uv, 0.0)
    m, n = s.seen.shape
    print("## Dinosaur, whole sequence: %d images, %d tracks, %d observations, every track in >= %d images"
          % (m, n, int(s.seen.sum()), int(s.seen.sum(0).min())))
    print()
    Pg = s.P
    Xg = triangulate(Pg, u0, s.seen)
    t0 = time.process_time()
    fg, bad_g = refine_all(Pg, Xg, u0, s.seen)
    tg = time.process_time() - t0
    given = rms(Pg, Xg, u0, s.seen)
    best = rms(fg.P, fg.X, u0, s.seen)
    rows = [("provided cameras, DLT points", "-", given, best, "%.1f" % tg, bad_g)]
    results = []
    for k in (2, 3, 4):
        for iterations in (30, 100, 200):
            try:
                r = ours(s, u0, k, iterations)
            except subsfm.Error as e:
                rows.append(("ours, tracks in >= %d images, %d iterations" % (k, iterations), "-", (np.nan, np.nan),
                             (np.nan, np.nan), "-", str(e.status)))
                continue
            results.append(r)
            rows.append(("ours, tracks in >= %d images (%d), %d iterations" % (k, r["tracks"], iterations),
                         "%.2f" % r["fact_s"], r["start"], r["final"], "%.1f" % r["total_s"], r["polished"]))
    best_rms = min([best[0]] + [r["final"][0] for r in results])
    print("| start | factorization CPU (s) | start RMS / median (px) | final RMS / median (px) | "
          "whole pipeline CPU (s) | tracks re-triangulated |")
    print("|---|---|---|---|---|---|")
    for name, ft, st, fi, tt, bad in rows:
        print("| %s | %s | %.3f / %.3f | %.4f / %.4f | %s | %s |" % (name, ft, st[0], st[1], fi[0], fi[1], tt, bad))
    reach = sum(r["final"][0] <= 1.02 * best_rms for r in results)
    print()
    print("Lowest RMS from any start: %.4f px; our initialisation within 2%% of it in %d of %d starts."
          % (best_rms, reach, len(results)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
