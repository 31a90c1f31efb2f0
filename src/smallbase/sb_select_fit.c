/* sb_select_fit.c - re-projection fits under the models the calibrated
 * refinement (src/refine) does not parameterise: linear motion (T^i = m_i t
 * with the direction t held) and rotation only (T = 0, points at infinity);
 * the rotation-only start; the check of a collinear structure.
 *
 * The fit alternates two kinds of small Gauss-Newton steps on
 *     F = sum_i sum_p || pi(y_p^i) - x_p^i ||^2,  y_p^i = R^i (X_p - m_i t):
 *   point step: X_p with the cameras held (3 unknowns, J = pi'(y) R^i);
 *   frame step: R^i <- exp([w]_x) R^i and m_i with the points held (4 unknowns,
 *     dy/dw = -[y]_x, dy/dm = -R^i t; 3 unknowns for rotation only),
 * each kept only where it lowers that point's or frame's cost, so F never
 * rises. The coupling of the two blocks (the bas-relief valley) is what the
 * full refinement resolves and this does not: it is a cheap fit for judging a
 * constrained model, started from that model's own small-baseline answer. */
#include "smallbase/sb_select.h"
#include "smallbase/sb_internal.h"
#include "core/linalg.h"
#include <math.h>
#include <string.h>

/* pi'(y): the 2 x 3 Jacobian of (y1, y2) / y3. */
static void projection_jacobian(double P[6], const double y[3])
{
    double iz = 1.0 / y[2];
    P[0] = iz; P[1] = 0.0; P[2] = -y[0] * iz * iz;
    P[3] = 0.0; P[4] = iz; P[5] = -y[1] * iz * iz;
}

/* Solves the k x k (k <= 4) system A v = b, A symmetric positive semi-definite,
 * with a relative damping 1e-9 trace(A) on the diagonal (a direction the data
 * do not fix, such as the depth of a point at infinity, gets no step).
 * Returns 0 when A is not positive definite even then. */
static int solve_damped(double v[4], double A[16], const double b[4], int k)
{
    double L[16] = { 0 }, tr = 0.0, y[4];
    int i, j, q;
    for (i = 0; i < k; ++i) tr += A[i * 4 + i];
    if (!(tr > 0.0) || !isfinite(tr)) return 0;
    for (i = 0; i < k; ++i) A[i * 4 + i] += 1e-9 * tr;
    for (i = 0; i < k; ++i)
        for (j = 0; j <= i; ++j) {
            double s = A[i * 4 + j];
            for (q = 0; q < j; ++q) s -= L[i * 4 + q] * L[j * 4 + q];
            if (i == j) {
                if (!(s > 0.0)) return 0;
                L[i * 4 + i] = sqrt(s);
            } else {
                L[i * 4 + j] = s / L[j * 4 + j];
            }
        }
    for (i = 0; i < k; ++i) {
        double s = b[i];
        for (q = 0; q < i; ++q) s -= L[i * 4 + q] * y[q];
        y[i] = s / L[i * 4 + i];
    }
    for (i = k - 1; i >= 0; --i) {
        double s = y[i];
        for (q = i + 1; q < k; ++q) s -= L[q * 4 + i] * v[q];
        v[i] = s / L[i * 4 + i];
    }
    return 1;
}

/* Squared residual of point X in frame i (R, T of that frame); +inf behind. */
static double observation_cost(const double *xi, const double R[9], const double T[3],
                               const double X[3])
{
    double d[3] = { X[0] - T[0], X[1] - T[1], X[2] - T[2] }, y[3], ex, ey;
    sf_mat3_apply(y, R, d);
    if (!(y[2] > 0.0)) return INFINITY;
    ex = y[0] / y[2] - xi[0];
    ey = y[1] / y[2] - xi[1];
    return ex * ex + ey * ey;
}

/* One Gauss-Newton step on X_p (every frame), kept if it lowers the cost. */
static void point_step(double X[3], const double *x, int nf, int np, int p, const double *R,
                       const double *T)
{
    double A[16] = { 0 }, b[4] = { 0 }, v[4], Xn[3], before = 0.0, after = 0.0;
    int i, a, c;
    for (i = 0; i < nf; ++i) {
        const double *Ri = R + 9 * i, *Ti = T + 3 * i, *u = x + ((size_t)i * np + p) * 2;
        double d[3] = { X[0] - Ti[0], X[1] - Ti[1], X[2] - Ti[2] }, y[3], P[6], J[6], r[2];
        sf_mat3_apply(y, Ri, d);
        if (!(y[2] > 0.0)) return;
        projection_jacobian(P, y);
        for (a = 0; a < 2; ++a)
            for (c = 0; c < 3; ++c)
                J[a * 3 + c] = P[a * 3] * Ri[c] + P[a * 3 + 1] * Ri[3 + c] + P[a * 3 + 2] * Ri[6 + c];
        r[0] = y[0] / y[2] - u[0];
        r[1] = y[1] / y[2] - u[1];
        before += r[0] * r[0] + r[1] * r[1];
        for (a = 0; a < 3; ++a) {
            for (c = 0; c < 3; ++c) A[a * 4 + c] += J[a] * J[c] + J[3 + a] * J[3 + c];
            b[a] -= J[a] * r[0] + J[3 + a] * r[1];
        }
    }
    if (!solve_damped(v, A, b, 3)) return;
    for (a = 0; a < 3; ++a) Xn[a] = X[a] + v[a];
    for (i = 0; i < nf && after < before; ++i)
        after += observation_cost(x + ((size_t)i * np + p) * 2, R + 9 * i, T + 3 * i, Xn);
    if (after < before) memcpy(X, Xn, sizeof Xn);
}

/* One Gauss-Newton step on frame i: R^i (and m_i along t unless t is NULL). */
static void frame_step(double R[9], double T[3], double *m, const double *t, const double *x,
                       int np, int i, const double *X)
{
    const double *xi = x + (size_t)i * np * 2;
    double A[16] = { 0 }, b[4] = { 0 }, v[4], Rt[3] = { 0, 0, 0 }, Rn[9], Tn[3], dR[9], w[3];
    double before = 0.0, after = 0.0;
    int k = t != NULL ? 4 : 3, p, a, c;
    if (t != NULL) sf_mat3_apply(Rt, R, t);
    for (p = 0; p < np; ++p) {
        const double *Xp = X + 3 * p;
        double d[3] = { Xp[0] - T[0], Xp[1] - T[1], Xp[2] - T[2] }, y[3], P[6], G[12], r[2];
        sf_mat3_apply(y, R, d);
        if (!(y[2] > 0.0)) return;
        projection_jacobian(P, y);
        /* columns: -[y]_x (rotation), -R t (the magnitude m_i) */
        for (a = 0; a < 2; ++a) {
            const double *q = P + 3 * a;
            G[a * 4 + 0] = y[1] * q[2] - y[2] * q[1];   /* y x q = d(q . (w x y))/dw */
            G[a * 4 + 1] = y[2] * q[0] - y[0] * q[2];
            G[a * 4 + 2] = y[0] * q[1] - y[1] * q[0];
            G[a * 4 + 3] = -(q[0] * Rt[0] + q[1] * Rt[1] + q[2] * Rt[2]);
        }
        r[0] = y[0] / y[2] - xi[2 * p];
        r[1] = y[1] / y[2] - xi[2 * p + 1];
        before += r[0] * r[0] + r[1] * r[1];
        for (a = 0; a < k; ++a) {
            for (c = 0; c < k; ++c) A[a * 4 + c] += G[a] * G[c] + G[4 + a] * G[4 + c];
            b[a] -= G[a] * r[0] + G[4 + a] * r[1];
        }
    }
    if (!solve_damped(v, A, b, k)) return;
    w[0] = v[0]; w[1] = v[1]; w[2] = v[2];
    sf_rotation_exp(dR, w);
    sf_mat3_mul(Rn, dR, R);
    memcpy(Tn, T, sizeof Tn);
    if (t != NULL)
        for (a = 0; a < 3; ++a) Tn[a] = (*m + v[3]) * t[a];
    for (p = 0; p < np && after < before; ++p)
        after += observation_cost(xi + 2 * p, Rn, Tn, X + 3 * p);
    if (after < before) {
        memcpy(R, Rn, sizeof Rn);
        memcpy(T, Tn, sizeof Tn);
        if (t != NULL) *m += v[3];
    }
}

/* The line direction t of linear motion (unit, from the largest T^i) and
 * m_i = T^i . t; 0 when every T^i is zero. */
static int line_of_translations(double t[3], const sf_sb_candidate *c, int nf)
{
    double best = 0.0;
    int i;
    for (i = 1; i < nf; ++i) {
        double n = sf_norm3(c->T + 3 * i);
        if (n > best) {
            best = n;
            t[0] = c->T[3 * i] / n; t[1] = c->T[3 * i + 1] / n; t[2] = c->T[3 * i + 2] / n;
        }
    }
    return best > 0.0;
}

double sf_sb_fit_alternating(sf_sb_candidate *c, const double *x, int nf, int np, int rounds)
{
    double t[3] = { 0, 0, 0 }, cost;
    const double *tp = NULL;
    int k, i, p;
    if (c->motion == SUBSFM_MOTION_LINEAR) {
        if (!line_of_translations(t, c, nf)) return INFINITY;
        tp = t;
        for (i = 1; i < nf; ++i) {   /* onto the line: T^i = m_i t */
            double m = sf_dot3(c->T + 3 * i, t);
            c->T[3 * i] = m * t[0]; c->T[3 * i + 1] = m * t[1]; c->T[3 * i + 2] = m * t[2];
        }
    }
    for (k = 0; k < rounds; ++k) {
        for (p = 0; p < np; ++p) point_step(c->X + 3 * p, x, nf, np, p, c->R, c->T);
        for (i = 1; i < nf; ++i) {
            double m = tp != NULL ? sf_dot3(c->T + 3 * i, t) : 0.0;
            frame_step(c->R + 9 * i, c->T + 3 * i, &m, tp, x, np, i, c->X);
        }
    }
    cost = 0.0;
    for (i = 0; i < nf; ++i)
        for (p = 0; p < np; ++p)
            cost += observation_cost(x + ((size_t)i * np + p) * 2, c->R + 9 * i, c->T + 3 * i,
                                     c->X + 3 * p);
    c->cost = isfinite(cost) ? cost : INFINITY;
    return c->cost;
}

subsfm_status sf_sb_rotation_candidate(sf_sb_candidate *c, const double *x, int nf, int np,
                                       int rounds)
{
    subsfm_status st;
    int i, p;
    c->motion = SUBSFM_MOTION_ROTATION;
    c->method = SUBSFM_SB_METHOD_AUTO;
    c->converged = 1;
    memset(c->normal, 0, sizeof c->normal);
    sf_mat3_identity(c->R);
    memset(c->T, 0, sizeof(double) * 3 * (size_t)nf);
    for (i = 1; i < nf; ++i) {
        st = sf_sb_rotation_step(c->R + 9 * i, x, np, i, NULL, NULL);
        if (st != SUBSFM_OK) return c->status = st;
    }
    for (p = 0; p < np; ++p) {
        c->X[3 * p] = x[2 * p];
        c->X[3 * p + 1] = x[2 * p + 1];
        c->X[3 * p + 2] = 1.0;
    }
    sf_sb_fit_alternating(c, x, nf, np, rounds);
    c->status = isfinite(c->cost) ? SUBSFM_OK : SUBSFM_ERR_NO_CONVERGENCE;
    return c->status;
}

/* The best 3-D line through the points nearer than 10 median depths (far
 * points carry no shape): their mean, the eigenvalues w (ascending) of their
 * scatter and, with dir != NULL, its leading eigenvector. Returns the count
 * used (< 3: none), or a negative status. scratch: np doubles. */
static int best_line(double mean[3], double w[3], double *dir, const double *X, int np,
                     double *scratch)
{
    double C[9] = { 0 }, work[256], depth;
    size_t lwork = 0;
    subsfm_status st;
    int p, a, b, used = 0;
    for (p = 0; p < np; ++p) scratch[p] = X[3 * p + 2];
    depth = sf_sb_kth_smallest(scratch, (size_t)np, (size_t)np / 2);
    mean[0] = mean[1] = mean[2] = 0.0;
    for (p = 0; p < np; ++p)
        if (X[3 * p + 2] <= 10.0 * depth) {
            for (a = 0; a < 3; ++a) mean[a] += X[3 * p + a];
            ++used;
        }
    if (used < 3) return used;
    for (a = 0; a < 3; ++a) mean[a] /= used;
    for (p = 0; p < np; ++p) {
        double d[3] = { X[3 * p] - mean[0], X[3 * p + 1] - mean[1], X[3 * p + 2] - mean[2] };
        if (!(X[3 * p + 2] <= 10.0 * depth)) continue;
        for (a = 0; a < 3; ++a)
            for (b = 0; b < 3; ++b) C[a * 3 + b] += d[a] * d[b];
    }
    st = sf_sym_eig_lwork(dir != NULL ? 'V' : 'N', 3, &lwork);
    if (st != SUBSFM_OK) return st;
    if (lwork > sizeof work / sizeof work[0]) return SUBSFM_ERR_INTERNAL;
    st = sf_sym_eig(dir != NULL ? 'V' : 'N', 3, C, 3, w, work, lwork);
    if (st != SUBSFM_OK) return st;
    if (dir != NULL) memcpy(dir, C + 6, 3 * sizeof(double));   /* the largest eigenvalue's */
    scratch[0] = depth;
    return used;
}

subsfm_status sf_sb_structure_check(const double *X, int np, double sigma, double *scratch)
{
    double mean[3], w[3], depth, off_line;
    int used = best_line(mean, w, NULL, X, np, scratch);
    if (used < 0) return (subsfm_status)used;
    if (used < 3) return SUBSFM_ERR_DEGENERATE;
    depth = scratch[0];
    /* ascending: w[1] + w[0] is the spread off the best line; off the line
     * within the noise, or within 1e-6 of the spread along it (what the
     * refinement resolves on noise-free data: its cost stops near machine
     * precision, the points' positions near its square root) */
    off_line = sqrt(((w[0] > 0.0 ? w[0] : 0.0) + (w[1] > 0.0 ? w[1] : 0.0)) / used);
    if (!(off_line > 3.0 * sigma * depth) ||
        !(off_line > 1e-6 * sqrt((w[2] > 0.0 ? w[2] : 0.0) / used)))
        return SUBSFM_ERR_DEGENERATE;
    return SUBSFM_OK;
}

/* The sum of squared distances of frame i's image points from their best
 * 2-D line (total least squares): the smaller eigenvalue of their scatter. */
static double off_image_line(const double *xi, int np)
{
    double m[2] = { 0, 0 }, a = 0.0, b = 0.0, c = 0.0, half, diff;
    int p;
    for (p = 0; p < np; ++p) {
        m[0] += xi[2 * p] / np;
        m[1] += xi[2 * p + 1] / np;
    }
    for (p = 0; p < np; ++p) {
        const double u = xi[2 * p] - m[0], v = xi[2 * p + 1] - m[1];
        a += u * u;
        b += u * v;
        c += v * v;
    }
    half = 0.5 * (a + c);
    diff = 0.5 * (a - c);
    return half - sqrt(diff * diff + b * b);
}

subsfm_status sf_sb_collinear_check(const double *x, int nf, int np, double s2, double dof)
{
    double off = 0.0, q = (double)nf * (np - 2), bound = sf_sb_f_quantile_999(q, dof);
    int i;
    if (!isfinite(bound)) bound = sf_sb_chi2_quantile_999(q) / q;   /* s2 taken as exact */
    for (i = 0; i < nf; ++i) off += off_image_line(x + (size_t)i * np * 2, np);
    /* every frame's images on a line within the noise: the points lie on one
     * 3-D line, or on a plane through every camera centre; either way they fix
     * no rotation about it */
    return off / q <= s2 * bound ? SUBSFM_ERR_DEGENERATE : SUBSFM_OK;
}
