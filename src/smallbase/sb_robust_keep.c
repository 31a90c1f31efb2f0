/*
 * sb_robust_keep.c - which answer the auto mode returns once the robust stage
 * has run (robust = SUBSFM_SB_ROBUST_AUTO, include/subsfm.h): the robust
 * stage's, or the default solve's all-track optimum when the tracks the
 * robust stage set aside do not move the answer beyond the inliers' noise.
 *
 * Why a second test. The outlier test of sb_robust.c judges each track
 * against Gaussian noise; real windows' residuals are heavier-tailed (a broad
 * tail, 5-15% of the tracks at 20-90 times the median misfit per degree of
 * freedom), so it fires on most real windows, and the robust answer rests on
 * 85-95% of the tracks: a different answer, not always a better one. In the
 * per-track misfits alone a real window's tail and a generated window with
 * 10-30% gross tracks look alike (docs/smallbase.md, "Which answer"); what
 * tells them apart is what the set-aside tracks do to the answer.
 *
 * The test. Let theta_all be the all-track optimum (the default answer) and
 * theta_in the robust answer; F_in the inliers' cost (their whitened misfits,
 * each minimised over its inverse depth: the profile cost of the cameras).
 * If the set-aside tracks carry the same Gaussian noise as the inliers and
 * the model is right, theta_all - theta_in = d with Cov(d) = sigma^2 (A_in^-1
 * - A_all^-1) (A the Gauss-Newton matrices of the motion parameters with the
 * depths eliminated), and to second order
 *     [F_in(theta_all) - F_in(theta_in)] / sigma^2 = d^T A_in d / sigma^2,
 * a sum of k_m squared standard normals weighted by the eigenvalues of
 * I - A_in^(1/2) A_all^-1 A_in^(1/2), all in [0, 1): below chi^2 with the
 * k_m = 6 (nf - 1) - 1 motion parameters of the general model (the answer is
 * the unconstrained optimum). sigma^2 is the inliers' residual variance at
 * theta_in, F_in(theta_in) / (n_in (2 (nf - 1) - 1) - k_m) (each track's 2
 * (nf - 1) whitened coordinates less its depth; with a mask each track's 2 k
 * for its k observed moving frames, whitened by 1 / (k + 1)). The robust answer is
 * returned when the drop exceeds the 0.999 quantile of chi^2_{k_m}: the
 * all-track optimum is then wrong beyond its noise for the inliers' own
 * fit; otherwise the all-track optimum is returned (a false alarm of the
 * first test costs nothing) and the set-aside tracks stay marked in the
 * mask as suspects (SUBSFM_SB_STAGE_SUSPECTS).
 */
#include "sb_tracks.h"
#include "sb_select.h"

#include <math.h>

/* Gauss-Newton steps on a track's inverse depth, and halvings of a step. */
#define KEEP_DEPTH_STEPS 10
#define KEEP_HALVINGS 6
/* Noise floor (normalised units, squared): a noise-free window. */
#define KEEP_SIGMA2_FLOOR 1e-18

/* The whitened misfit of track p at inverse depth w under R, T (as
 * sf_sbt_misfits), with its slope *g and Gauss-Newton curvature *h in w:
 * e_i the residual of frame i, j_i = de_i / dw; with s = sum e_i, q = sum j_i,
 *     f = sum |e_i|^2 - |s|^2 / nf,  g = 2 (sum e_i.j_i - s.q / nf),
 *     h = 2 (sum |j_i|^2 - |q|^2 / nf)  (>= 0 by Cauchy-Schwarz).
 * HUGE_VAL when the point is behind a camera. */
static double misfit_in_depth(const double *x, const unsigned char *visible, int nf, int np, const double *R,
                              const double *T, double w, int p, double *g, double *h)
{
    const double *x0 = x + 2 * (size_t)p;
    double f = 0.0, s[2] = {0.0, 0.0}, q[2] = {0.0, 0.0}, ej = 0.0, jj = 0.0;
    int i, k = 0;
    for (i = 1; i < nf; ++i) {
        const double *u = x + ((size_t)i * np + p) * 2;
        double a[3], b[3], P[3], e[2], j[2];
        int r;
        if (visible != NULL && !visible[(size_t)i * np + p]) continue;
        ++k;
        sf_sbt_ray_and_baseline(a, b, R + 9 * (size_t)i, T + 3 * (size_t)i, x0);
        for (r = 0; r < 3; ++r) P[r] = a[r] - w * b[r];
        if (!(P[2] > 0.0)) return HUGE_VAL;
        for (r = 0; r < 2; ++r) {
            e[r] = P[r] / P[2] - u[r];
            j[r] = (P[r] * b[2] - b[r] * P[2]) / (P[2] * P[2]);
            f += e[r] * e[r];
            ej += e[r] * j[r];
            jj += j[r] * j[r];
            s[r] += e[r];
            q[r] += j[r];
        }
    }
    *g = 2.0 * (ej - (s[0] * q[0] + s[1] * q[1]) / (k + 1));
    *h = 2.0 * (jj - (q[0] * q[0] + q[1] * q[1]) / (k + 1));
    f -= (s[0] * s[0] + s[1] * s[1]) / (k + 1);
    return f == f ? (f > 0.0 ? f : 0.0) : HUGE_VAL;
}

/* The profile misfit of track p: its misfit minimised over the inverse
 * depth, from w (the answer's own) by safeguarded Gauss-Newton steps. */
static double profile_misfit(const double *x, const unsigned char *visible, int nf, int np, const double *R,
                             const double *T, double w, int p)
{
    double g, h, f = misfit_in_depth(x, visible, nf, np, R, T, w, p, &g, &h);
    int it, half;
    for (it = 0; it < KEEP_DEPTH_STEPS && f < HUGE_VAL && h > 0.0; ++it) {
        double step = -g / h, fn = HUGE_VAL, gn = 0.0, hn = 0.0;
        for (half = 0; half < KEEP_HALVINGS; ++half, step *= 0.5) {
            fn = misfit_in_depth(x, visible, nf, np, R, T, w + step, p, &gn, &hn);
            if (fn < f) break;
        }
        if (!(fn < f)) break;
        w += step;
        g = gn;
        h = hn;
        if (f - fn <= 1e-12 * f) {
            f = fn;
            break;
        }
        f = fn;
    }
    return f;
}

static double inverse(double z) { return z > 0.0 ? 1.0 / z : 0.0; }

/* Observed moving frames of track p. */
static int moving_frames(const unsigned char *visible, int nf, int np, int p)
{
    int i, k = 0;
    for (i = 1; i < nf; ++i) k += visible == NULL || visible[(size_t)i * np + p];
    return k;
}

int sf_sbt_robust_answer_moves(const double *x, const unsigned char *visible, int nf, int np,
                               const unsigned char *inl, const double *R_all, const double *T_all,
                               const double *Z_all, const double *R_in, const double *T_in, const double *Z_in)
{
    const int km = 6 * (nf - 1) - 1;
    double f_all = 0.0, f_in = 0.0, dof = -km, sigma2;
    int p;
    for (p = 0; p < np; ++p) {
        double a, b;
        if (!inl[p]) continue;
        a = profile_misfit(x, visible, nf, np, R_all, T_all, inverse(Z_all[p]), p);
        b = profile_misfit(x, visible, nf, np, R_in, T_in, inverse(Z_in[p]), p);
        if (!(b < HUGE_VAL)) continue;    /* not placed by the robust answer: not judged */
        if (!(a < HUGE_VAL)) return 1;    /* an inlier the all-track optimum puts behind a camera */
        f_all += a;
        f_in += b;
        dof += 2.0 * moving_frames(visible, nf, np, p) - 1.0; /* its coordinates less its depth */
    }
    if (!(dof > 0.0)) return 1;           /* too few inliers to judge: the robust answer */
    sigma2 = f_in / dof;
    if (!(sigma2 > KEEP_SIGMA2_FLOOR)) sigma2 = KEEP_SIGMA2_FLOOR;
    return f_all - f_in > sigma2 * sf_sb_chi2_quantile_999((double)km);
}
