/* sb_depths.c - the inverse depths of Algorithm 1 step 3a and of known
 * translation directions: the smallest eigenvector of a diagonal-minus-low-
 * rank matrix, by inverse iteration (Woodbury) and the secular equation
 * (core/dlr.c). */
#include "smallbase/sb_internal.h"
#include "core/dlr.h"
#include "core/kernels.h"
#include "core/linalg.h"
#include <math.h>
#include <string.h>

/* ---- Depths --------------------------------------------------------------------------- */

/* Columns of J in the depth steps below: k directions times (3 + sc) basis vectors. */
#define SB_DEPTH_MAX_COLS 18

subsfm_status sf_sb_depth_scratch(int np, int k, size_t *doubles)
{
    size_t lwork = 0, total;
    int ov = 0;
    subsfm_status st = sf_sym_eig_lwork('V', SB_DEPTH_MAX_COLS, &lwork);
    if (st != SUBSFM_OK) return st;
    (void)k;
    /* Y (np x 18), D, D^-1/2, w (np each); C, M (18 x 18), y, eigenvalues (18); lwork */
    total = sf_size_mul((size_t)np, SB_DEPTH_MAX_COLS + 3, &ov);
    total = sf_size_add(total, 2 * SB_DEPTH_MAX_COLS * SB_DEPTH_MAX_COLS + 2 * SB_DEPTH_MAX_COLS + lwork, &ov);
    if (ov) return SUBSFM_ERR_SIZE_OVERFLOW;
    *doubles = total;
    return SUBSFM_OK;
}

/* G = sum_j B(t_j)^T (I - K_j K_j^T) B(t_j) with K_j = [Q1, S(:, s0_j .. s0_j+sc-1)]
 * (orthonormal columns), then zeta = its smallest eigenvector (unit, sum > 0).
 * G = D - J J^T with D_p = sum_j |B(t_j) row p|^2 and J = [B(t_j)^T K_j]_j
 * (np x k (3 + sc), at most 18 columns) is never formed: inverse iteration on
 * G + shift by Woodbury, (G + s)^-1 = D_s^-1/2 (I + Y C^-1 Y^T) D_s^-1/2 with
 * Y = D_s^-1/2 J and the capacitance C = I - Y^T Y (k(3+sc) square, positive
 * definite as G + s is); the secular equation when it does not settle. O(np k^2)
 * time, O(np k) memory. Unobserved points (D_p = 0 to rounding: at the focus
 * of expansion of every t_j) are left out and get the mean of the others. */
static subsfm_status smallest_projected_eigvec(double *zeta, const double *start, const double *t,
                                               int k, const int *s0, int sc, const double *S,
                                               const double *q1, const double *xs,
                                               const double *ys, int np, double *scratch,
                                               size_t scratch_doubles)
{
    const size_t m = (size_t)2 * np;
    const int kc = 3 + sc, cols = k * kc;
    double *Y = scratch, *D = Y + (size_t)np * cols, *dh = D + np, *w = dh + np;
    double *C = w + np, *M = C + cols * cols, *y = M + cols * cols, *ev = y + cols, *work = ev + cols;
    size_t lwork, need = 0;
    double sum = 0.0, norm = 0.0, trace = 0.0, dmax = 0.0, shift, diff = HUGE_VAL, mean = 0.0;
    int j, c, p, it, observed = 0, chol;
    subsfm_status st = sf_sb_depth_scratch(np, k, &need);
    if (st != SUBSFM_OK) return st;
    if (cols > SB_DEPTH_MAX_COLS || scratch_doubles < need) return SUBSFM_ERR_INTERNAL;
    lwork = scratch_doubles - (size_t)(work - scratch);
    memset(D, 0, sizeof(double) * np);
    for (j = 0; j < k; ++j) {
        const double *tj = t + 3 * j;
        for (p = 0; p < np; ++p) {
            double al = tj[2] * xs[p] - tj[0], be = tj[2] * ys[p] - tj[1];
            D[p] += al * al + be * be;
            for (c = 0; c < kc; ++c) {
                const double *K = c < 3 ? q1 + (size_t)c * m : S + (size_t)(s0[j] + c - 3) * m;
                Y[p + (size_t)(j * kc + c) * np] = al * K[p] + be * K[np + p];
            }
        }
    }
    for (p = 0; p < np; ++p) {
        if (D[p] > dmax) dmax = D[p];
        trace += D[p];
        for (c = 0; c < cols; ++c) trace -= Y[p + (size_t)c * np] * Y[p + (size_t)c * np];
    }
    if (!(dmax > 0.0) || !(trace > 0.0) || !isfinite(trace)) return SUBSFM_ERR_DEGENERATE;
    /* the shift of the inverse iteration: the smallest eigenvalue is 0 without
     * noise and well separated otherwise */
    shift = 1e-12 * trace / np + 1e-300;
    for (p = 0; p < np; ++p) {
        if (D[p] > SB_UNOBSERVED * dmax) {
            dh[p] = 1.0 / sqrt(D[p] + shift);
            ++observed;
        } else {
            dh[p] = 0.0;
        }
        for (c = 0; c < cols; ++c) Y[p + (size_t)c * np] *= dh[p];
    }
    sf_syrk_lower('T', cols, np, -1.0, Y, np, 0.0, C, cols);
    for (c = 0; c < cols; ++c) C[c + c * cols] += 1.0;
    chol = sf_cholesky(cols, C, cols) == SUBSFM_OK;
    if (chol) {
        double n0 = 0.0;
        if (start != NULL)
            for (p = 0; p < np; ++p) n0 += start[p] * start[p];
        n0 = sqrt(n0);
        for (p = 0; p < np; ++p) w[p] = n0 > 0.0 && isfinite(n0) ? start[p] / n0 : 1.0 / sqrt((double)np);
        for (it = 0; it < 40 && diff > 1e-10; ++it) {
            double nv = 0.0, d = 0.0, sgn = 0.0;
            /* zeta = (G + shift)^-1 w; Y^T zeta and zeta += Y y four columns per
             * pass (each sum in the order of sf_dot and of the column loop: the
             * same bits) */
            for (p = 0; p < np; ++p) zeta[p] = dh[p] * w[p];
            sf_kernel_dots(y, cols, np, Y, (size_t)np, zeta);
            (void)sf_cholesky_solve(cols, 1, C, cols, y, cols);
            sf_kernel_add_columns(zeta, np, cols, Y, (size_t)np, y);
            for (p = 0; p < np; ++p) {
                zeta[p] *= dh[p];
                nv += zeta[p] * zeta[p];
                sgn += zeta[p] * w[p];
            }
            nv = sqrt(nv);
            if (!(nv > 0.0) || !isfinite(nv)) break;
            if (sgn < 0.0) nv = -nv;
            for (p = 0; p < np; ++p) {
                double z = dh[p] > 0.0 ? zeta[p] / nv : 0.0;
                d += (z - w[p]) * (z - w[p]);
                w[p] = z;
            }
            diff = sqrt(d);
        }
    }
    if (!(diff <= 1e-10)) {
        /* converged to 1e-10 otherwise (the refit and the outer iteration polish further) */
        /* the secular equation of G = D - J J^T (Y = diag(dh) J; rows with dh = 0 left out) */
        const sf_dlr_matrix g = { np, cols, D, Y, dh, -HUGE_VAL, 1e-14 };
        const sf_dlr_scratch ds = { M, ev, work, lwork };
        st = sf_dlr_smallest_eigpair(w, NULL, &g, &ds);
        if (st != SUBSFM_OK) return st;
    }
    for (p = 0; p < np; ++p) sum += w[p];
    if (sum < 0.0)
        for (p = 0; p < np; ++p) w[p] = -w[p];
    if (observed < np) {
        for (p = 0; p < np; ++p) mean += w[p];
        mean /= observed;
        for (p = 0; p < np; ++p)
            if (!(dh[p] > 0.0)) w[p] = mean;
    }
    sum = 0.0;
    for (p = 0; p < np; ++p) { sum += w[p]; norm += w[p] * w[p]; }
    norm = sqrt(norm);
    if (!(norm > 0.0) || !isfinite(sum)) return SUBSFM_ERR_DEGENERATE;
    for (p = 0; p < np; ++p) zeta[p] = w[p] / norm;
    return SUBSFM_OK;
}

subsfm_status sf_sb_inverse_depths_general(double *zeta, const double *S, const double *q1,
                                           const double *xs, const double *ys, int np,
                                           double *scratch, size_t scratch_doubles)
{
    return sf_sb_inverse_depths_general_from(zeta, NULL, S, q1, xs, ys, np, scratch, scratch_doubles);
}

subsfm_status sf_sb_inverse_depths_general_from(double *zeta, const double *start, const double *S,
                                                const double *q1, const double *xs,
                                                const double *ys, int np, double *scratch,
                                                size_t scratch_doubles)
{
    /* H Phi(zeta) = [-H_x zeta, -H_y zeta, H_z zeta] = S U (Algorithm 1, 3a): with
     * S orthonormal, U = S^T H Phi(zeta) and the residual of column w is
     * (I - S S^T) H E_w zeta; in 2np-space (P - S S^T) E_w zeta. E_x, E_y, E_z are
     * B(t) for t = (-1,0,0), (0,-1,0), (0,0,1). */
    static const double t[9] = { -1, 0, 0, 0, -1, 0, 0, 0, 1 };
    static const int s0[3] = { 0, 0, 0 };
    return smallest_projected_eigvec(zeta, start, t, 3, s0, 3, S, q1, xs, ys, np, scratch, scratch_doubles);
}

subsfm_status sf_sb_inverse_depths_given_directions(double *zeta, double *c, const double *t, int k,
                                                    const double *S, const double *q1,
                                                    const double *xs, const double *ys, int np,
                                                    double *scratch, size_t scratch_doubles)
{
    int s0[3] = { 0, 1, 2 }, j, p;
    subsfm_status st;
    if (k < 1 || k > 3) return SUBSFM_ERR_INTERNAL;
    st = smallest_projected_eigvec(zeta, NULL, t, k, s0, 1, S, q1, xs, ys, np, scratch, scratch_doubles);
    if (st != SUBSFM_OK || c == NULL) return st;
    for (j = 0; j < k; ++j) {
        /* c_j = u_j^T B(t_j) zeta (u_j lies in range(P)) */
        const double *tj = t + 3 * j, *u = S + (size_t)j * 2 * np;
        double acc = 0.0;
        for (p = 0; p < np; ++p)
            acc += zeta[p] * ((tj[2] * xs[p] - tj[0]) * u[p] + (tj[2] * ys[p] - tj[1]) * u[np + p]);
        c[j] = acc;
    }
    return SUBSFM_OK;
}
