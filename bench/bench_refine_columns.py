"""Refinement columns for the papers' tables (bench-only helper; numpy + subsfm).

Other benchmarks import this module (PYTHONPATH has bench/) to add

  * the paper-000 "optimal" column: the re-projection error minimised by subsfm's own
    Levenberg-Marquardt, started from the ground truth (paper 000, section 4, item 2);
  * a "<solver> + refine" column: the same minimisation started from a solver's output
    (e.g. the hybrid algorithm's R, T, Z);
  * sigma-hat after projective refinement for the paper-001 tables (001 (41)).

    import bench_refine_columns as rc
    opt = rc.optimal(x, R_true, T_true, Z_true, X_true=X_true)   # .R .T .Z (+ .seconds)
    hyb = rc.refined(x, R_hyb, T_hyb, Z_hyb)                     # hybrid + refine
    s = rc.sigma_hat_refined(u, P_est, X_est)                    # px, after refinement
    n = rc.normal_of(opt.T)                                      # plane normal of general-motion T

The returned R, T, Z are in the subsfm convention with the scale of the start, so the
paper-000 error measures (subsfm.eval, scale-invariant) apply directly. A start that
subsfm rejects (a point behind a camera, no translation) raises subsfm.Error: count it
as a failure of that trial."""
import time

import numpy as np

import subsfm


class Column:
    """R (nf,3,3), T (nf,3), Z (np,), X (np,3), normal (planar) or None, cost (sum of
    squared residuals, normalised units), rms_px, iterations, converged, seconds."""

    def __init__(self, **kw):
        self.__dict__.update(kw)


def _run(x, R, T, Z, X, planar, normal, focal_px, **kw):
    t0 = time.perf_counter()
    out = subsfm.refine(x, R, T, Z=Z, X=X, planar=planar, normal=normal, focal_px=focal_px, **kw)
    seconds = time.perf_counter() - t0
    x = np.asarray(x, dtype=float)
    return Column(R=out.R, T=out.T, Z=out.Z, X=out.X, normal=out.normal, cost=out.cost,
                  rms_px=float(np.sqrt(out.cost / (x.shape[0] * x.shape[1]))) * focal_px,
                  iterations=out.iterations, converged=out.converged, seconds=seconds)


def optimal(x, R_true, T_true, Z_true, X_true=None, planar=False, normal=None, focal_px=250.0,
            **kw):
    """The paper's optimal algorithm: minimise F(R, T, X) from the ground truth (R_true,
    T_true and the true points X_true (np,3), or Z_true on the frame-0 rays of the noisy
    x[0] when X_true is None). planar=True keeps the centres in a plane (normal: the
    true normal). focal_px only scales rms_px (and a robust loss). Returns a Column."""
    return _run(x, R_true, T_true, None if X_true is not None else Z_true, X_true, planar,
                normal, focal_px, **kw)


def refined(x, R, T, Z, planar=False, normal=None, focal_px=250.0, **kw):
    """A solver's output (R, T, Z; points on the frame-0 rays) refined to the minimum of
    F. planar=True with the solver's normal keeps the planar model. Returns a Column."""
    return _run(x, R, T, Z, None, planar, normal, focal_px, **kw)


def normal_of(T):
    """Unit normal of the plane that best fits the centres T (nf,3) through T[0] = 0: the
    direction of least spread (for the normal error of a general-motion refinement)."""
    return np.linalg.svd(np.asarray(T, dtype=float)[1:])[2][-1]


def sigma_hat_refined(u, P, X, **kw):
    """sigma-hat = sqrt(F / d) in pixels after projective refinement from (P (m,3,4),
    X (4,n)) for the pixel tracks u (m,n,2); d = 2mn - 3n - 11m + 15 (paper 001 (41))."""
    u = np.asarray(u, dtype=float)
    m, n = u.shape[0], u.shape[1]
    out = subsfm.refine_projective(u, P, X, **kw)
    d = 2 * m * n - 3 * n - 11 * m + 15
    return float(np.sqrt(out.cost / d)) if d > 0 else float("nan")
