/* sb_steps.c - the numerical steps of paper 000 section 2 (see sb_internal.h
 * for the notation and what each function computes). */
#include "smallbase/sb_internal.h"
#include <math.h>
#include <string.h>

/* ---- Rotation step (1) ---------------------------------------------------------- */

static void mat3_inverse_transpose(double out[9], const double m[9], double det)
{
    /* cofactor matrix / det = (m^-1)^T */
    out[0] = (m[4] * m[8] - m[5] * m[7]) / det;
    out[1] = (m[5] * m[6] - m[3] * m[8]) / det;
    out[2] = (m[3] * m[7] - m[4] * m[6]) / det;
    out[3] = (m[2] * m[7] - m[1] * m[8]) / det;
    out[4] = (m[0] * m[8] - m[2] * m[6]) / det;
    out[5] = (m[1] * m[6] - m[0] * m[7]) / det;
    out[6] = (m[1] * m[5] - m[2] * m[4]) / det;
    out[7] = (m[2] * m[3] - m[0] * m[5]) / det;
    out[8] = (m[0] * m[4] - m[1] * m[3]) / det;
}

static double frob9(const double m[9])
{
    double s = 0.0;
    int i;
    for (i = 0; i < 9; ++i) s += m[i] * m[i];
    return sqrt(s);
}

subsfm_status sf_sb_polar_rotation(double R[9], const double M[9])
{
    /* Scaled Newton iteration X <- (g X + (g X)^-T) / 2 (Higham): quadratic
     * convergence to the orthogonal polar factor, which is the nearest rotation
     * when det M > 0. Cheaper than a 3x3 SVD; the SVD handles the rest. */
    double X[9], Y[9], det, scale = frob9(M);
    int it, i;
    if (!(scale > 0.0) || !isfinite(scale)) return SUBSFM_ERR_DEGENERATE;
    for (i = 0; i < 9; ++i) X[i] = M[i] / scale;
    det = sf_mat3_det(X);
    if (!(det > 1e-6)) return sf_nearest_rotation(R, M);
    for (it = 0; it < 30; ++it) {
        double g, diff = 0.0;
        int last = 0;
        det = sf_mat3_det(X);
        if (!(det > 0.0)) return sf_nearest_rotation(R, M);
        mat3_inverse_transpose(Y, X, det);
        g = sqrt(frob9(Y) / frob9(X));
        for (i = 0; i < 9; ++i) {
            double nx = 0.5 * (g * X[i] + Y[i] / g);
            diff += fabs(nx - X[i]);
            X[i] = nx;
        }
        if (last || diff < 1e-15) break;
        last = diff < 1e-8; /* quadratic convergence: one more step reaches rounding */
    }
    if (it == 30) return sf_nearest_rotation(R, M);
    for (i = 0; i < 9; ++i) R[i] = X[i];
    return SUBSFM_OK;
}

subsfm_status sf_sb_polar_rotation_from(double R[9], const double M[9], const double R0[9])
{
    /* Newton on SO(3) for max tr(R^T M) from R0: with X = R^T M, S = sym(X),
     * v = vee(X - X^T), the step R := R exp([w]) solves (tr(X) I - S) w = v
     * (the second-order model of tr(exp(-[w]) X)). Quadratic convergence; a
     * few steps when R0 is the previous iterate's rotation. Falls back to
     * sf_sb_polar_rotation when the model is not concave or the steps stall. */
    double Rc[9], X[9], E[9], Rn[9];
    int it, i;
    for (i = 0; i < 9; ++i) Rc[i] = R0[i];
    for (it = 0; it < 12; ++it) {
        double v[3], A[9], tr, det, w[3], inv[9], wn;
        sf_mat3_mul_at_b(X, Rc, M);
        tr = X[0] + X[4] + X[8];
        v[0] = X[7] - X[5];
        v[1] = X[2] - X[6];
        v[2] = X[3] - X[1];
        /* A = tr I - sym(X) */
        A[0] = tr - X[0]; A[4] = tr - X[4]; A[8] = tr - X[8];
        A[1] = A[3] = -0.5 * (X[1] + X[3]);
        A[2] = A[6] = -0.5 * (X[2] + X[6]);
        A[5] = A[7] = -0.5 * (X[5] + X[7]);
        det = sf_mat3_det(A);
        if (!(A[0] > 0.0) || !(A[0] * A[4] - A[1] * A[3] > 0.0) || !(det > 1e-12 * tr * tr * tr))
            return sf_sb_polar_rotation(R, M);
        mat3_inverse_transpose(inv, A, det); /* A symmetric: inverse = inverse^T */
        for (i = 0; i < 3; ++i) w[i] = inv[3 * i] * v[0] + inv[3 * i + 1] * v[1] + inv[3 * i + 2] * v[2];
        wn = sf_norm3(w);
        if (!isfinite(wn)) return sf_sb_polar_rotation(R, M);
        sf_rotation_exp(E, w);
        sf_mat3_mul(Rn, Rc, E);
        for (i = 0; i < 9; ++i) Rc[i] = Rn[i];
        if (wn < 1e-14) break;
    }
    if (it == 12) return sf_sb_polar_rotation(R, M);
    for (i = 0; i < 9; ++i) R[i] = Rc[i];
    return SUBSFM_OK;
}

subsfm_status sf_sb_rotation_step(double R[9], const double *x, int np, int frame, const double *T,
                                  const double *zeta)
{
    /* (1): R^i (x_p - T^i zeta_p) is parallel to x_p^i. Maximise
     * sum_p u_p^T R a_p = <R, sum_p u_p a_p^T> (orthogonal Procrustes). */
    double M[9] = { 0 };
    int p, a, b;
    const double *x0 = x, *xi = x + (size_t)frame * np * 2;
    for (p = 0; p < np; ++p) {
        double av[3] = { x0[2 * p], x0[2 * p + 1], 1.0 };
        double uv[3] = { xi[2 * p], xi[2 * p + 1], 1.0 };
        double na, nu;
        if (T != NULL)
            for (a = 0; a < 3; ++a) av[a] -= T[a] * zeta[p];
        na = sf_norm3(av);
        nu = sf_norm3(uv);
        if (!(na > 0.0)) continue;
        for (a = 0; a < 3; ++a)
            for (b = 0; b < 3; ++b) M[3 * a + b] += (uv[a] / nu) * (av[b] / na);
    }
    return sf_sb_polar_rotation(R, M);
}

subsfm_status sf_sb_rotation_step_weighted(double R[9], const double *x, int np, int frame,
                                           const double *T, const double *zeta, const double *w,
                                           const double *R_start)
{
    /* (1) with fixed weights: maximise sum_p w_p u_p^T R a_p (u_p, a_p not
     * normalised). Any positive weights give the exact rotation on exact data;
     * w_p = 1 / (|u_p| |x_p|) weighs like the unit rays of sf_sb_rotation_step
     * up to a factor 1 + O(tau) per point and needs no square root here. */
    double M[9] = { 0 };
    int p;
    const double *x0 = x, *xi = x + (size_t)frame * np * 2;
    for (p = 0; p < np; ++p) {
        double a0 = x0[2 * p], a1 = x0[2 * p + 1], a2 = 1.0;
        double u0 = w[p] * xi[2 * p], u1 = w[p] * xi[2 * p + 1], u2 = w[p];
        if (T != NULL) {
            a0 -= T[0] * zeta[p];
            a1 -= T[1] * zeta[p];
            a2 -= T[2] * zeta[p];
        }
        M[0] += u0 * a0; M[1] += u0 * a1; M[2] += u0 * a2;
        M[3] += u1 * a0; M[4] += u1 * a1; M[5] += u1 * a2;
        M[6] += u2 * a0; M[7] += u2 * a1; M[8] += u2 * a2;
    }
    return R_start != NULL ? sf_sb_polar_rotation_from(R, M, R_start) : sf_sb_polar_rotation(R, M);
}

/* ---- Displacements ---------------------------------------------------------------- */

subsfm_status sf_sb_displacement_matrix(double *D, const double *x, int np, int nf, const double *R)
{
    int i, p;
    const size_t ld = (size_t)2 * np;
    for (i = 1; i < nf; ++i) {
        const double *Ri = R + 9 * (size_t)i;
        const double *xi = x + (size_t)i * np * 2;
        double *col = D + (size_t)(i - 1) * ld;
        for (p = 0; p < np; ++p) {
            double u[3] = { xi[2 * p], xi[2 * p + 1], 1.0 }, w[3];
            sf_mat3_apply_t(w, Ri, u); /* warp to the reference frame: R^T x^i */
            if (!(w[2] > 1e-12 * sf_norm3(w))) return SUBSFM_ERR_NO_CONVERGENCE;
            col[p] = w[0] / w[2] - x[2 * p];
            col[np + p] = w[1] / w[2] - x[2 * p + 1];
        }
    }
    return SUBSFM_OK;
}

void sf_sb_correct_displacements(double *D, int np, int n, const double *T, const double *zeta)
{
    int k, p;
    const size_t ld = (size_t)2 * np;
    for (k = 0; k < n; ++k) {
        double tz = T[3 * k + 2];
        double *col = D + (size_t)k * ld;
        for (p = 0; p < np; ++p) {
            double f = 1.0 - tz * zeta[p];
            col[p] *= f;
            col[np + p] *= f;
        }
    }
}

void sf_sb_whiten_columns(double *M, int rows, int n, int ld, int inverse)
{
    double c = inverse ? (sqrt(n + 1.0) - 1.0) / n : (1.0 / sqrt(n + 1.0) - 1.0) / n;
    int r, k;
    for (r = 0; r < rows; ++r) {
        double sum = 0.0;
        for (k = 0; k < n; ++k) sum += M[r + (size_t)k * ld];
        for (k = 0; k < n; ++k) M[r + (size_t)k * ld] += c * sum;
    }
}

/* ---- Annihilator ------------------------------------------------------------------- */

void sf_sb_rotational_flow(double *psi, const double *xs, const double *ys, int np)
{
    int p;
    const size_t ld = (size_t)2 * np;
    for (p = 0; p < np; ++p) {
        double x = xs[p], y = ys[p];
        psi[p] = -x * y;
        psi[ld + p] = 1.0 + x * x;
        psi[2 * ld + p] = -y;
        psi[np + p] = -(1.0 + y * y);
        psi[ld + np + p] = x * y;
        psi[2 * ld + np + p] = x;
    }
}

subsfm_status sf_sb_annihilator_lwork(int np, size_t *lwork)
{
    size_t a = 0, b = 0;
    subsfm_status st = sf_qr_lwork(2 * np, 3, &a);
    if (st == SUBSFM_OK) st = sf_qr_apply_lwork('L', 'N', 2 * np, 3, 3, &b);
    if (st == SUBSFM_OK) *lwork = a > b ? a : b;
    return st;
}

subsfm_status sf_sb_annihilator_factor(double *qr, double qtau[3], double *q1, const double *xs,
                                       const double *ys, int np, double *work, size_t lwork)
{
    const int m = 2 * np;
    subsfm_status st;
    int j;
    sf_sb_rotational_flow(qr, xs, ys, np);
    st = sf_qr(m, 3, qr, m, qtau, work, lwork);
    if (st != SUBSFM_OK) return st;
    memset(q1, 0, sizeof(double) * (size_t)m * 3);
    for (j = 0; j < 3; ++j) q1[j + (size_t)j * m] = 1.0;
    return sf_qr_apply('L', 'N', m, 3, 3, qr, m, qtau, q1, m, work, lwork);
}

void sf_sb_project_rotation_out(double *V, int k, const double *q1, int np)
{
    /* one pass for the three dot products, one for the update */
    const size_t m = (size_t)2 * np;
    const double *qa = q1, *qb = q1 + m, *qc = q1 + 2 * m;
    int j;
    size_t r;
    for (j = 0; j < k; ++j) {
        double *v = V + (size_t)j * m;
        double pa = 0.0, pb = 0.0, pc = 0.0;
        for (r = 0; r < m; ++r) {
            pa += qa[r] * v[r];
            pb += qb[r] * v[r];
            pc += qc[r] * v[r];
        }
        for (r = 0; r < m; ++r) v[r] -= pa * qa[r] + pb * qb[r] + pc * qc[r];
    }
}

subsfm_status sf_sb_apply_h_lwork(int np, int k, size_t *lwork)
{
    return sf_qr_apply_lwork('L', 'T', 2 * np, k, 3, lwork);
}

subsfm_status sf_sb_apply_h(double *out, const double *in, int k, const double *qr,
                            const double qtau[3], int np, double *scratch, double *work,
                            size_t lwork)
{
    const int m = 2 * np;
    subsfm_status st;
    int j;
    memcpy(scratch, in, sizeof(double) * (size_t)m * k);
    st = sf_qr_apply('L', 'T', m, k, 3, qr, m, qtau, scratch, m, work, lwork);
    if (st != SUBSFM_OK) return st;
    for (j = 0; j < k; ++j)
        memcpy(out + (size_t)j * (m - 3), scratch + (size_t)j * m + 3, sizeof(double) * (size_t)(m - 3));
    return SUBSFM_OK;
}

subsfm_status sf_sb_apply_ht(double *out, const double *in, int k, const double *qr,
                             const double qtau[3], int np, double *work, size_t lwork)
{
    const int m = 2 * np;
    int j;
    for (j = 0; j < k; ++j) {
        double *o = out + (size_t)j * m;
        o[0] = o[1] = o[2] = 0.0;
        memcpy(o + 3, in + (size_t)j * (m - 3), sizeof(double) * (size_t)(m - 3));
    }
    return sf_qr_apply('L', 'N', m, k, 3, qr, m, qtau, out, m, work, lwork);
}

/* ---- Factorization -------------------------------------------------------------- */

subsfm_status sf_sb_factor_lwork(int np, int n, size_t *lwork)
{
    size_t a = 0, b = 0;
    subsfm_status st = sf_svd_lwork('S', 'S', 2 * np, n, &a);
    if (st == SUBSFM_OK) st = sf_sym_eig_lwork('V', n, &b);
    if (st == SUBSFM_OK) *lwork = a > b ? a : b;
    return st;
}

subsfm_status sf_sb_factor_displacements(double *S, double *s, double *Vt, const double *A, int np,
                                         int n, double *scratch, double *work, size_t lwork)
{
    const int m = 2 * np;
    const int mn = m < n ? m : n;
    int j, c, r, k;
    for (j = 0; j < n; ++j) s[j] = 0.0;
    if (n > 12 || m < n) {
        /* many frames: LAPACK's SVD */
        memcpy(scratch, A, sizeof(double) * (size_t)m * n);
        return sf_svd('S', 'S', m, n, scratch, m, s, S, m, Vt, mn, work, lwork);
    }
    {
        /* few frames: eigenvectors V of A^T A (n x n, dsyev), s = sqrt(eigenvalues),
         * S = A V / s re-orthonormalised (modified Gram-Schmidt, twice). The
         * leading vectors are as accurate as the SVD's; singular values below
         * about 1e-8 s1 are not resolved (they only feed the noise estimate). */
        double *G = scratch, *V = G, *lam = G + n * n;
        subsfm_status st;
        sf_gemm('T', 'N', n, n, m, 1.0, A, m, A, m, 0.0, G, n);
        st = sf_sym_eig('V', n, G, n, lam, work, lwork);
        if (st != SUBSFM_OK) return st;
        /* eigenvalues ascending: column n-1-j of V is the j-th singular direction */
        sf_gemm('N', 'N', m, n, n, 1.0, A, m, V, n, 0.0, S, m);
        for (j = 0; j < n / 2; ++j) /* reverse the column order in place */
            for (r = 0; r < m; ++r) {
                double t = S[r + (size_t)j * m];
                S[r + (size_t)j * m] = S[r + (size_t)(n - 1 - j) * m];
                S[r + (size_t)(n - 1 - j) * m] = t;
            }
        for (j = 0; j < n; ++j) {
            const double *v = V + (size_t)(n - 1 - j) * n;
            double *sj = S + (size_t)j * m, nrm;
            int pass;
            s[j] = lam[n - 1 - j] > 0.0 ? sqrt(lam[n - 1 - j]) : 0.0;
            for (c = 0; c < n; ++c) Vt[j + (size_t)c * mn] = v[c];
            for (pass = 0; pass < 2; ++pass)
                for (k = 0; k < j; ++k) {
                    const double *sk = S + (size_t)k * m;
                    double d = 0.0;
                    for (r = 0; r < m; ++r) d += sk[r] * sj[r];
                    for (r = 0; r < m; ++r) sj[r] -= d * sk[r];
                }
            nrm = 0.0;
            for (r = 0; r < m; ++r) nrm += sj[r] * sj[r];
            nrm = sqrt(nrm);
            if (!isfinite(nrm)) return SUBSFM_ERR_NO_CONVERGENCE;
            if (!(nrm > 1e-280)) {
                /* an exactly null direction: any unit vector orthogonal to the others */
                for (r = 0; r < m; ++r) sj[r] = r == j ? 1.0 : 0.0;
                for (k = 0; k < j; ++k) {
                    const double *sk = S + (size_t)k * m;
                    double d = sk[j];
                    for (r = 0; r < m; ++r) sj[r] -= d * sk[r];
                }
                nrm = 0.0;
                for (r = 0; r < m; ++r) nrm += sj[r] * sj[r];
                nrm = sqrt(nrm);
                s[j] = 0.0;
            }
            for (r = 0; r < m; ++r) sj[r] /= nrm;
        }
        return SUBSFM_OK;
    }
}

/* ---- Depths --------------------------------------------------------------------------- */

/* Columns of J in the depth steps below: k directions times (3 + sc) basis vectors. */
#define SB_DEPTH_MAX_COLS 18

/* D_p at or below this fraction of max D: the point sits at the focus of expansion
 * of every direction (to rounding), its row of J is zero as well, and its
 * coordinate of zeta is not observed (section "Depths" of sb_internal.h). */
#define SB_UNOBSERVED 1e-28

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

/* The secular equation (see sb_internal.h): for lambda below min D,
 * G z = lambda z has z = (D - lambda)^-1 J c with M(lambda) c = 0,
 * M(lambda) = I - J^T (D - lambda)^-1 J = I - Y^T W Y, W = (dh^2 (D - lambda))^-1.
 * The smallest eigenvalue m(lambda) of M decreases (m' = -|z|^2 for the unit
 * eigenvector c: J^T (D - lambda)^-2 J is the derivative of J^T (D - lambda)^-1 J)
 * and is concave (each term j_p j_p^T / (D_p - lambda) is convex), so it has
 * one root below min D, the smallest eigenvalue of G (G <= D: by interlacing
 * it is at most min D; in the depth steps G >= 0 and the root is >= 0, found
 * from lambda = 0 at once without noise). Newton steps (from the left they overshoot, from the
 * right they converge monotonically) kept inside a bisection bracket. */
subsfm_status sf_sb_secular_smallest(double *z, const double *Y, const double *D, const double *dh,
                                     int np, int c, double *M, double *ev, double *work, size_t lwork)
{
    double lo = -HUGE_VAL, hi = HUGE_VAL, lambda = 0.0;
    int p, a, b, it;
    subsfm_status st;
    for (p = 0; p < np; ++p)
        if (dh[p] > 0.0 && D[p] < hi) hi = D[p];
    if (!(hi < HUGE_VAL)) return SUBSFM_ERR_DEGENERATE;
    for (it = 0; it < 100; ++it) {
        double m, nz = 0.0, next;
        for (b = 0; b < c; ++b)
            for (a = 0; a < c; ++a) M[a + b * c] = a == b ? 1.0 : 0.0;
        for (p = 0; p < np; ++p) {
            double wgt;
            if (!(dh[p] > 0.0)) continue;
            wgt = 1.0 / (dh[p] * dh[p] * (D[p] - lambda));
            for (b = 0; b < c; ++b) {
                double yb = wgt * Y[p + (size_t)b * np];
                for (a = 0; a <= b; ++a) M[a + b * c] -= Y[p + (size_t)a * np] * yb;
            }
        }
        st = sf_sym_eig('V', c, M, c, ev, work, lwork);
        if (st != SUBSFM_OK) return st;
        m = ev[0];
        for (p = 0; p < np; ++p) {
            double acc = 0.0;
            if (!(dh[p] > 0.0)) { z[p] = 0.0; continue; }
            for (a = 0; a < c; ++a) acc += Y[p + (size_t)a * np] * M[a];
            z[p] = acc / (dh[p] * (D[p] - lambda)); /* (D - lambda)^-1 J c */
            nz += z[p] * z[p];
        }
        if (!(nz > 0.0) || !isfinite(nz)) return SUBSFM_ERR_DEGENERATE;
        if (fabs(m) <= 1e-14) break; /* the rounding level of M */
        if (m > 0.0) lo = lambda; else hi = lambda;
        next = lambda + m / nz;
        if (!(next > lo && next < hi)) next = lo > -HUGE_VAL ? 0.5 * (lo + hi) : hi - 1.0 - 2.0 * fabs(hi);
        if (!(hi - lo > 4e-16 * fabs(hi))) break;
        lambda = next;
    }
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
            /* zeta = (G + shift)^-1 w */
            for (p = 0; p < np; ++p) zeta[p] = dh[p] * w[p];
            for (c = 0; c < cols; ++c) y[c] = sf_dot(Y + (size_t)c * np, zeta, np);
            (void)sf_cholesky_solve(cols, 1, C, cols, y, cols);
            for (c = 0; c < cols; ++c) {
                const double *yc = Y + (size_t)c * np, yv = y[c];
                for (p = 0; p < np; ++p) zeta[p] += yc[p] * yv;
            }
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
        st = sf_sb_secular_smallest(w, Y, D, dh, np, cols, M, ev, work, lwork);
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

/* ---- Translation direction of one flow field -------------------------------------------- */

subsfm_status sf_sb_direction_scratch(int np, size_t *doubles)
{
    size_t lwork = 0;
    subsfm_status st = sf_svd_lwork('N', 'A', np, 9, &lwork);
    if (st != SUBSFM_OK) return st;
    *doubles = (size_t)9 * np + 81 + 9 + lwork;
    return SUBSFM_OK;
}

subsfm_status sf_sb_flow_translation_direction(double t[3], const double *g, const double *xs,
                                               const double *ys, int np, double *scratch,
                                               size_t scratch_doubles)
{
    /* A flow f = zeta (t_z x - t) + omega x x - (omega x x)_z x satisfies
     * t . (x x f) = x^T [(t . omega) I - sym(t omega^T)] x: linear in t and the
     * symmetric s (the continuous epipolar constraint). */
    double *Mx = scratch, *vt = Mx + (size_t)9 * np, *sv = vt + 81, *work = sv + 9;
    size_t need = 0, lwork;
    double nt;
    int p, a;
    subsfm_status st = sf_sb_direction_scratch(np, &need);
    if (st != SUBSFM_OK) return st;
    if (scratch_doubles < need) return SUBSFM_ERR_INTERNAL;
    lwork = scratch_doubles - ((size_t)9 * np + 90);
    for (p = 0; p < np; ++p) {
        double x = xs[p], y = ys[p], fx = g[p], fy = g[np + p];
        double row[9] = { -fy, fx, x * fy - y * fx, -x * x, -y * y, -1.0, -2.0 * x * y, -2.0 * x, -2.0 * y };
        for (a = 0; a < 9; ++a) Mx[p + (size_t)a * np] = row[a];
    }
    st = sf_svd('N', 'A', np, 9, Mx, np, sv, NULL, 1, vt, 9, work, lwork);
    if (st != SUBSFM_OK) return st;
    for (a = 0; a < 3; ++a) t[a] = vt[8 + 9 * a];
    nt = sf_norm3(t);
    if (!(nt > 1e-12)) return SUBSFM_ERR_DEGENERATE;
    for (a = 0; a < 3; ++a) t[a] /= nt;
    return SUBSFM_OK;
}

/* ---- Translations for fixed depths, cost ---------------------------------------------------- */

/* Phi(zeta) (2np x 3, ld 2np), then projected: P Phi(zeta). */
static void projected_phi(double *phi, const double *zeta, const double *q1, const double *xs,
                          const double *ys, int np)
{
    const size_t m = (size_t)2 * np;
    int p;
    for (p = 0; p < np; ++p) {
        phi[p] = -zeta[p];
        phi[np + p] = 0.0;
        phi[m + p] = 0.0;
        phi[m + np + p] = -zeta[p];
        phi[2 * m + p] = xs[p] * zeta[p];
        phi[2 * m + np + p] = ys[p] * zeta[p];
    }
    sf_sb_project_rotation_out(phi, 3, q1, np);
}

/* Solve the symmetric positive definite 3x3 system N x = b in place (Cholesky). */
static int solve_spd3(const double N[9], double *b, int nrhs)
{
    double l00, l10, l20, l11, l21, l22;
    int j;
    if (!(N[0] > 0.0)) return 0;
    l00 = sqrt(N[0]);
    l10 = N[1] / l00;
    l20 = N[2] / l00;
    l11 = N[4] - l10 * l10;
    if (!(l11 > 1e-14 * N[4])) return 0;
    l11 = sqrt(l11);
    l21 = (N[5] - l20 * l10) / l11;
    l22 = N[8] - l20 * l20 - l21 * l21;
    if (!(l22 > 1e-14 * N[8])) return 0;
    l22 = sqrt(l22);
    for (j = 0; j < nrhs; ++j) {
        double *x = b + 3 * j;
        double y0 = x[0] / l00, y1 = (x[1] - l10 * y0) / l11, y2 = (x[2] - l20 * y0 - l21 * y1) / l22;
        x[2] = y2 / l22;
        x[1] = (y1 - l21 * x[2]) / l11;
        x[0] = (y0 - l10 * x[1] - l20 * x[2]) / l00;
    }
    return 1;
}

/* ---- Refinement of the direction of one flow field ([7]) --------------------------------- */

/* The error of direction t for the flow field g (2np): with depths and the
 * rotation free, g_p = zeta_p b_p(t) + (Q1 w)_p + noise, b_p(t) = (t_z x_p - t_x,
 * t_z y_p - t_y); zeta_p eliminated per point leaves the component of
 * g_p - (Q1 w)_p along the normal n_p of b_p, w eliminated by least squares
 * (3x3). r (np) receives those components; returns |r|^2 (HUGE_VAL when the
 * rotation is not fixed). work: 4 np doubles. A point at the focus of
 * expansion of t (b_p = 0) fits any flow: its component is 0. */
static double direction_error(double *r, const double t[3], const double *g, const double *q1,
                              const double *xs, const double *ys, int np, double *work)
{
    const size_t m = (size_t)2 * np;
    double *A = work, N[9] = { 0 }, w[3] = { 0 }, e = 0.0;
    int p, a, b;
    for (p = 0; p < np; ++p) {
        double bx = t[2] * xs[p] - t[0], by = t[2] * ys[p] - t[1], nb = sqrt(bx * bx + by * by);
        double nx = nb > 0.0 ? -by / nb : 0.0, ny = nb > 0.0 ? bx / nb : 0.0;
        r[p] = nx * g[p] + ny * g[np + p];
        for (a = 0; a < 3; ++a) A[p + (size_t)a * np] = nx * q1[p + a * m] + ny * q1[np + p + a * m];
    }
    for (a = 0; a < 3; ++a) {
        for (b = 0; b < 3; ++b) N[a + 3 * b] = sf_dot(A + (size_t)a * np, A + (size_t)b * np, np);
        w[a] = sf_dot(A + (size_t)a * np, r, np);
    }
    if (!solve_spd3(N, w, 1)) return HUGE_VAL;
    for (p = 0; p < np; ++p) {
        r[p] -= A[p] * w[0] + A[p + np] * w[1] + A[p + 2 * (size_t)np] * w[2];
        e += r[p] * r[p];
    }
    return e;
}

/* t on the unit sphere moved by (da, db) along the orthonormal e1, e2. */
static void direction_moved(double out[3], const double t[3], const double e1[3], const double e2[3],
                            double da, double db)
{
    double n;
    int a;
    for (a = 0; a < 3; ++a) out[a] = t[a] + da * e1[a] + db * e2[a];
    n = sf_norm3(out);
    for (a = 0; a < 3; ++a) out[a] /= n;
}

subsfm_status sf_sb_refine_flow_direction(double t[3], const double *g, const double *q1, const double *xs,
                                          const double *ys, int np, double *scratch, size_t scratch_doubles)
{
    double *r = scratch, *r1 = r + np, *r2 = r1 + np, *work = r2 + np;
    double E, lambda = 1e-3;
    int it, a;
    if (scratch_doubles < (size_t)7 * np) return SUBSFM_ERR_INTERNAL;
    E = direction_error(r, t, g, q1, xs, ys, np, work);
    if (!isfinite(E)) return SUBSFM_OK; /* nothing to refine: keep the linear estimate */
    for (it = 0; it < 30 && E > 0.0; ++it) {
        /* Levenberg-Marquardt on the 2 tangent coordinates, forward differences */
        const double h = 1e-7;
        double e1[3], e2[3], tn[3], J11 = 0.0, J12 = 0.0, J22 = 0.0, g1 = 0.0, g2 = 0.0, En = HUGE_VAL;
        int p, tries;
        /* e1: the axis least aligned with t, made orthogonal; e2 = t x e1 */
        a = fabs(t[0]) <= fabs(t[1]) && fabs(t[0]) <= fabs(t[2]) ? 0 : fabs(t[1]) <= fabs(t[2]) ? 1 : 2;
        e1[0] = e1[1] = e1[2] = 0.0;
        e1[a] = 1.0;
        {
            double d = sf_dot(e1, t, 3), n;
            for (p = 0; p < 3; ++p) e1[p] -= d * t[p];
            n = sf_norm3(e1);
            for (p = 0; p < 3; ++p) e1[p] /= n;
        }
        e2[0] = t[1] * e1[2] - t[2] * e1[1];
        e2[1] = t[2] * e1[0] - t[0] * e1[2];
        e2[2] = t[0] * e1[1] - t[1] * e1[0];
        direction_moved(tn, t, e1, e2, h, 0.0);
        if (!isfinite(direction_error(r1, tn, g, q1, xs, ys, np, work))) break;
        direction_moved(tn, t, e1, e2, 0.0, h);
        if (!isfinite(direction_error(r2, tn, g, q1, xs, ys, np, work))) break;
        for (p = 0; p < np; ++p) {
            double j1 = (r1[p] - r[p]) / h, j2 = (r2[p] - r[p]) / h;
            J11 += j1 * j1;
            J12 += j1 * j2;
            J22 += j2 * j2;
            g1 -= j1 * r[p];
            g2 -= j2 * r[p];
        }
        for (tries = 0; tries < 8; ++tries) {
            double a11 = J11 * (1.0 + lambda), a22 = J22 * (1.0 + lambda), det = a11 * a22 - J12 * J12;
            double da, db;
            if (!(det > 0.0)) { lambda *= 10.0; continue; }
            da = (a22 * g1 - J12 * g2) / det;
            db = (a11 * g2 - J12 * g1) / det;
            direction_moved(tn, t, e1, e2, da, db);
            En = direction_error(r1, tn, g, q1, xs, ys, np, work);
            if (En < E) break;
            lambda *= 10.0;
        }
        if (!(En < E)) break;
        {
            const double gain = E - En;
            memcpy(t, tn, sizeof(double) * 3);
            memcpy(r, r1, sizeof(double) * np);
            E = En;
            lambda = fmax(lambda * 0.1, 1e-12);
            if (gain <= 1e-12 * En) break;
        }
    }
    return SUBSFM_OK;
}

subsfm_status sf_sb_fit_translations(double *Tw, const double *zeta, const double *A, const double *q1,
                                     const double *xs, const double *ys, int np, int n, double *scratch)
{
    const size_t m = (size_t)2 * np;
    double *phi = scratch, N[9];
    int a, b, k;
    projected_phi(phi, zeta, q1, xs, ys, np);
    for (a = 0; a < 3; ++a)
        for (b = 0; b < 3; ++b) N[a + 3 * b] = sf_dot(phi + a * m, phi + b * m, m);
    for (k = 0; k < n; ++k)
        for (a = 0; a < 3; ++a) Tw[3 * k + a] = sf_dot(phi + a * m, A + (size_t)k * m, m);
    if (!solve_spd3(N, Tw, n)) return SUBSFM_ERR_RANK_DEFICIENT;
    return SUBSFM_OK;
}

double sf_sb_cost(const double *zeta, const double *Tw, const double *A, const double *q1,
                  const double *xs, const double *ys, int np, int n, double *scratch)
{
    const size_t m = (size_t)2 * np;
    double total = 0.0;
    int k, p;
    size_t r;
    for (k = 0; k < n; ++k) {
        const double *t = Tw + 3 * k, *ak = A + (size_t)k * m;
        for (p = 0; p < np; ++p) {
            scratch[p] = zeta[p] * (t[2] * xs[p] - t[0]);
            scratch[np + p] = zeta[p] * (t[2] * ys[p] - t[1]);
        }
        sf_sb_project_rotation_out(scratch, 1, q1, np);
        for (r = 0; r < m; ++r) {
            double d = ak[r] - scratch[r];
            total += d * d;
        }
    }
    return total;
}

/* ---- Gauss-Newton refit ------------------------------------------------------------------ */

static int refit_nparams(int np, int n, int mode, int r)
{
    return mode == SF_SB_REFIT_FREE ? np + 3 * n : np + 3 * r + r * n;
}

/* Every refit takes the structured step below (no np x np matrix): FREE, BASIS
 * with r = 1 (linear motion) and r = 2 (the planar methods). The dense normal
 * equations it replaced are the test reference (dense_refit_step in
 * tests/c/test_smallbase_scale.c: one step equal to rounding). */
static size_t structured_doubles(int np, int n, int mode, int r, int *ov);

subsfm_status sf_sb_refit_scratch(int np, int n, int mode, int r, size_t *doubles)
{
    size_t q, total;
    int ov = 0;
    if ((mode != SF_SB_REFIT_FREE && mode != SF_SB_REFIT_BASIS) || r < 1 || r > 3)
        return SUBSFM_ERR_INTERNAL;
    q = (size_t)refit_nparams(np, n, mode, r);
    /* the structured step's work, then delta, theta, theta' (q), residual (2np), Tw' (3n) */
    total = sf_size_add(structured_doubles(np, n, mode, r, &ov), 3 * q + 2 * (size_t)np + 3 * (size_t)n, &ov);
    if (ov) return SUBSFM_ERR_SIZE_OVERFLOW;
    *doubles = total;
    return SUBSFM_OK;
}

static void basis_to_tw(double *Tw, const double *V, const double *M, int r, int n)
{
    int k, a, b;
    for (k = 0; k < n; ++k)
        for (a = 0; a < 3; ++a) {
            double s = 0.0;
            for (b = 0; b < r; ++b) s += V[3 * b + a] * M[r * k + b];
            Tw[3 * k + a] = s;
        }
}

/* Tw of a parameter vector theta = [zeta | V | M]. */
static void theta_to_tw(double *Tw, const double *theta, int np, int n, int mode, int r)
{
    if (mode == SF_SB_REFIT_FREE)
        memcpy(Tw, theta + np, sizeof(double) * 3 * (size_t)n);
    else
        basis_to_tw(Tw, theta + np, theta + np + 3 * r, r, n);
}

/* The local Jacobian dt_k / d theta (3 x qk, column-major) and the global
 * indices of its columns. Returns qk. */
static int motion_jacobian(double *Dt, int *idx, const double *theta, int k, int np, int mode, int r)
{
    int a, b;
    if (mode == SF_SB_REFIT_FREE) {
        memset(Dt, 0, sizeof(double) * 9);
        for (a = 0; a < 3; ++a) { Dt[a + 3 * a] = 1.0; idx[a] = np + 3 * k + a; }
        return 3;
    } else {
        const double *V = theta + np, *Mk = theta + np + 3 * r + r * k;
        int qk = 4 * r;
        memset(Dt, 0, sizeof(double) * 3 * (size_t)qk);
        for (b = 0; b < r; ++b)
            for (a = 0; a < 3; ++a) {
                Dt[a + 3 * (3 * b + a)] = Mk[b]; /* d(V m_k)/dV_ab = m_kb e_a */
                idx[3 * b + a] = np + 3 * b + a;
            }
        for (b = 0; b < r; ++b) {
            for (a = 0; a < 3; ++a) Dt[a + 3 * (3 * r + b)] = V[3 * b + a];
            idx[3 * r + b] = np + 3 * r + r * k + b;
        }
        return qk;
    }
}

/* ---- The structured Gauss-Newton step (FREE, and BASIS with r = 1, 2) -------------------------
 *
 * The normal equations of the refit in zeta (np) and the motion parameters m
 * (qm: Tw for FREE, (V, M) for BASIS) are
 *   [N_zz  E   ] [dz]   [g_z]      N_zz = Dz - W W^T + mu u u^T,  W = [B_k^T Q1]_k,
 *   [E^T   N_mm] [dm] = [g_m],     E = [B_k^T P Phi Dt_k]_k (np x qm),
 * Dz_p = sum_k |B_k row p|^2, u = zeta / |zeta| the gauge direction with its
 * penalty mu, N_mm (qm x qm) the motion block. None of the np x np matrices is
 * formed, and the low rank does not grow with the frames: B_k row p is
 * M_p t_k with M_p = [-1 0 x_p; 0 -1 y_p], so the row p of B_k^T K (K = Q1 or
 * P Phi, 2np x 3, rows K_p 2 x 3) is t_k^T (M_p^T K_p). With G_p = M_p^T (Q1)_p,
 * F_p = M_p^T (P Phi)_p (3 x 3 each) and R R^T = sum_k t_k t_k^T (R 3 x 3):
 *   W W^T = W' W'^T,  W'_p = R^T G_p (9 entries),   E_p = Le vec(F_p) (Le qm x 9),
 * so the point block Z = [W' | vec F | u | g_z] has 20 columns for any nf.
 * Eliminating dz: with M0 = Dz - W' W'^T, Y = Dz^-1/2 Z and H = Y^T Y (20 x 20),
 *   M0^-1 = Dz^-1 + Dz^-1 W' C^-1 W'^T Dz^-1,   C = I - W'^T Dz^-1 W' (9 x 9, Woodbury),
 * so every form a^T M0^-1 b over the columns [F u g_z] is H_ab + H_aw C^-1 H_wb;
 * Sherman-Morrison adds mu u u^T; the Schur complement
 * S = N_mm - Le (F^T N_zz^-1 F) Le^T (qm x qm, Cholesky) gives dm, and
 * dz = N_zz^-1 (g_z - E dm) point by point. Cost O(np (n + 20^2)) per step,
 * memory O(np).
 *
 * Why this elimination order: N_zz alone is well conditioned (the gauge
 * direction (zeta, -Tw) of the full system mixes zeta and m, so it is not a
 * near-null vector of N_zz), so C is as well; the Schur complement onto zeta of
 * the dense path (D - L L^T) is singular up to the gauge penalty, and a Woodbury
 * solve of it would go through a near-singular capacitance. The damping, the
 * gauge weight mu and the penalties are those of the dense normal equations
 * (FREE: Dz and A3 scaled by 1 + lambda; BASIS: every diagonal entry), so the
 * steps agree with them to rounding. A point with Dz_p = 0 to rounding (at the
 * focus of expansion of every translation) does not enter the cost: it is left
 * out of the step (dz_p = 0). */

#define SG_Z 20 /* point-block columns: W' (9) | vec F (9) | u | g_z */

static int motion_nparams(int n, int mode, int r) { return mode == SF_SB_REFIT_FREE ? 3 * n : 3 * r + r * n; }

/* Doubles of the structured step's work: Z (20 np), Dz, |W_p|^2, dh (np each),
 * P Phi (6np), residual (2np); H (400), C (81), X (99), Q (121), Le (9 qm),
 * N_mm, S (qm^2 each), Le Q (10 qm), g_m, dm (qm), coefficients (20), R (9), eigenvalues (3),
 * the 3 x 3 dsyev work. */
static size_t structured_doubles(int np, int n, int mode, int r, int *ov)
{
    const size_t qm = (size_t)motion_nparams(n, mode, r);
    size_t lw = 0, total;
    if (sf_sym_eig_lwork('V', 3, &lw) != SUBSFM_OK) *ov = 1;
    total = sf_size_mul((size_t)np, SG_Z + 11, ov);
    return sf_size_add(total, 400 + 81 + 99 + 121 + 9 * qm + 2 * qm * qm + 12 * qm + SG_Z + 12 + lw, ov);
}

typedef struct sg_system {
    int np, n, qm, mode;
    double *Z;            /* np x 20: W' | vec F | u | g_z, rows scaled by dh */
    double *Dz, *w2, *dh; /* np: Dz_p, |W_p|^2, the current row scale of Z */
    double *phi, *f;      /* P Phi (2np x 3), a residual column (2np) */
    double *H, *C, *X, *Q, *Le, *Nmm, *S, *T1, *gm, *dm, *coef, *R, *ev, *work;
    size_t lwork;
    double PtP[9];        /* (P Phi)^T (P Phi) */
    double KF[9], sum_dz, sum_w2; /* FREE: for the gauge weight (sg_free_mu) */
    double TT[9];         /* sum_k t_k t_k^T */
    const double *Tw;     /* the translations of the assembly (3 x n) */
    double mu;            /* BASIS: the gauge weight (FREE: computed per damping) */
    double dzmax;
} sg_system;

static void sg_layout(sg_system *s, double *work, size_t doubles, int np, int n, int mode, int r)
{
    const int qm = motion_nparams(n, mode, r);
    s->np = np;
    s->n = n;
    s->qm = qm;
    s->mode = mode;
    s->Z = work;
    s->Dz = s->Z + (size_t)np * SG_Z;
    s->w2 = s->Dz + np;
    s->dh = s->w2 + np;
    s->phi = s->dh + np;
    s->f = s->phi + 6 * (size_t)np;
    s->H = s->f + 2 * (size_t)np;
    s->C = s->H + 400;
    s->X = s->C + 81;
    s->Q = s->X + 99;
    s->Le = s->Q + 121;
    s->Nmm = s->Le + 9 * (size_t)qm;
    s->S = s->Nmm + (size_t)qm * qm;
    s->T1 = s->S + (size_t)qm * qm;
    s->gm = s->T1 + 10 * (size_t)qm;
    s->dm = s->gm + qm;
    s->coef = s->dm + qm;
    s->R = s->coef + SG_Z;
    s->ev = s->R + 9;
    s->work = s->ev + 3;
    s->lwork = doubles - (size_t)(s->work - work);
}

/* Z, Dz, |W_p|^2, Le, N_mm and g_m at theta (Tw its translations), undamped;
 * the BASIS gauge weight and penalties (as the dense normal equations of the
 * test reference). */
static subsfm_status sg_assemble(sg_system *s, const double *theta, const double *Tw, int r, const double *A,
                                 const double *q1, const double *xs, const double *ys)
{
    const int np = s->np, n = s->n, qm = s->qm;
    const size_t m = (size_t)2 * np;
    double *uc = s->Z + (size_t)18 * np, *gz = s->Z + (size_t)19 * np;
    double Dt[36], TT[9] = { 0 }, znorm, trace = 0.0;
    int idx[12], k, p, a, b, c, i, j;
    subsfm_status st;
    memset(s->Z, 0, sizeof(double) * (size_t)np * SG_Z);
    memset(s->Dz, 0, sizeof(double) * np);
    memset(s->Nmm, 0, sizeof(double) * (size_t)qm * qm);
    memset(s->gm, 0, sizeof(double) * qm);
    memset(s->Le, 0, sizeof(double) * 9 * (size_t)qm);
    projected_phi(s->phi, theta, q1, xs, ys, np);
    for (a = 0; a < 3; ++a)
        for (b = 0; b < 3; ++b) s->PtP[a + 3 * b] = sf_dot(s->phi + a * m, s->phi + b * m, m);
    for (k = 0; k < n; ++k) {
        const double *t = Tw + 3 * k, *ak = A + (size_t)k * m;
        double pr[3], *f = s->f;
        int qk = motion_jacobian(Dt, idx, theta, k, np, s->mode, r);
        for (a = 0; a < 3; ++a)
            for (b = 0; b < 3; ++b) TT[a + 3 * b] += t[a] * t[b];
        /* residual r_k = A_k - P B(t_k) zeta */
        for (p = 0; p < np; ++p) {
            f[p] = theta[p] * (t[2] * xs[p] - t[0]);
            f[np + p] = theta[p] * (t[2] * ys[p] - t[1]);
        }
        sf_sb_project_rotation_out(f, 1, q1, np);
        for (i = 0; i < (int)m; ++i) f[i] = ak[i] - f[i];
        for (c = 0; c < 3; ++c) pr[c] = sf_dot(s->phi + c * m, f, m);
        for (p = 0; p < np; ++p) {
            double al = t[2] * xs[p] - t[0], be = t[2] * ys[p] - t[1];
            s->Dz[p] += al * al + be * be;
            gz[p] += al * f[p] + be * f[np + p]; /* B^T P r = B^T r */
        }
        for (i = 0; i < qk; ++i) {
            double acc = 0.0;
            for (a = 0; a < 3; ++a) acc += Dt[a + 3 * i] * pr[a];
            s->gm[idx[i] - np] += acc;
            if (s->mode == SF_SB_REFIT_FREE) continue; /* Le = T^T (x) I3, N_mm = I (x) PtP: implicit */
            /* E_p(idx_i) += (t_k^T F_p) Dt(:, i) = sum_ac t_a Dt(c, i) F_p(a, c) */
            for (a = 0; a < 3; ++a)
                for (c = 0; c < 3; ++c) s->Le[(idx[i] - np) + (size_t)(3 * a + c) * qm] += t[a] * Dt[c + 3 * i];
            for (j = 0; j < qk; ++j) {
                double v = 0.0;
                for (a = 0; a < 3; ++a)
                    for (b = 0; b < 3; ++b) v += Dt[a + 3 * i] * s->PtP[a + 3 * b] * Dt[b + 3 * j];
                s->Nmm[(idx[i] - np) + (size_t)(idx[j] - np) * qm] += v;
            }
        }
    }
    memcpy(s->TT, TT, sizeof TT);
    s->Tw = Tw;
    /* R R^T = sum_k t_k t_k^T: its Cholesky factor when well conditioned (general
     * motion), else R = V diag(sqrt(max(ev, 0))) from the eigenvectors */
    memcpy(s->R, TT, sizeof TT);
    if (sf_cholesky(3, s->R, 3) != SUBSFM_OK || !(s->R[8] > 1e-6 * s->R[0] && s->R[4] > 1e-6 * s->R[0])) {
        memcpy(s->R, TT, sizeof TT);
        st = sf_sym_eig('V', 3, s->R, 3, s->ev, s->work, s->lwork);
        if (st != SUBSFM_OK) return st;
        for (j = 0; j < 3; ++j) {
            double sq = s->ev[j] > 0.0 ? sqrt(s->ev[j]) : 0.0;
            for (a = 0; a < 3; ++a) s->R[a + 3 * j] *= sq;
        }
    } else {
        s->R[3] = s->R[6] = s->R[7] = 0.0; /* the upper triangle held TT */
    }
    s->dzmax = s->sum_dz = s->sum_w2 = 0.0;
    memset(s->KF, 0, sizeof s->KF);
    znorm = sf_dot(theta, theta, np);
    for (p = 0; p < np; ++p) {
        const double x = xs[p], y = ys[p];
        double G[9], w = 0.0;
        for (c = 0; c < 3; ++c) {
            const double qx = q1[p + c * m], qy = q1[np + p + c * m];
            const double fx = s->phi[p + c * m], fy = s->phi[np + p + c * m];
            /* rows of M_p^T K_p: -K_x, -K_y, x K_x + y K_y */
            G[c] = -qx; G[3 + c] = -qy; G[6 + c] = x * qx + y * qy;
            s->Z[p + (size_t)(9 + c) * np] = -fx;
            s->Z[p + (size_t)(12 + c) * np] = -fy;
            s->Z[p + (size_t)(15 + c) * np] = x * fx + y * fy;
        }
        for (j = 0; j < 3; ++j)
            for (c = 0; c < 3; ++c) {
                double v = s->R[3 * j] * G[c] + s->R[3 * j + 1] * G[3 + c] + s->R[3 * j + 2] * G[6 + c];
                s->Z[p + (size_t)(3 * j + c) * np] = v;
                w += v * v;
            }
        s->w2[p] = w;
        s->dh[p] = 1.0;
        s->sum_dz += s->Dz[p];
        s->sum_w2 += w;
        if (s->mode == SF_SB_REFIT_FREE) {
            /* KF += F_p^T TT F_p */
            double TF[9];
            for (a = 0; a < 3; ++a)
                for (c = 0; c < 3; ++c)
                    TF[a + 3 * c] = TT[a] * s->Z[p + (size_t)(9 + c) * np] + TT[a + 3] * s->Z[p + (size_t)(12 + c) * np] +
                                    TT[a + 6] * s->Z[p + (size_t)(15 + c) * np];
            for (a = 0; a < 3; ++a)
                for (c = 0; c < 3; ++c)
                    s->KF[a + 3 * c] += s->Z[p + (size_t)(9 + a) * np] * TF[3 * c] +
                                        s->Z[p + (size_t)(12 + a) * np] * TF[1 + 3 * c] +
                                        s->Z[p + (size_t)(15 + a) * np] * TF[2 + 3 * c];
        }
        trace += s->Dz[p] - w;
        uc[p] = theta[p] / sqrt(znorm);
        if (s->Dz[p] > s->dzmax) s->dzmax = s->Dz[p];
    }
    s->mu = 0.0;
    if (s->mode == SF_SB_REFIT_BASIS) {
        /* mu = the mean diagonal entry of the full normal equations; the GL(r)
         * gauge of (V, M) penalised along V X, as the dense normal equations did */
        const double *Vc = theta + np;
        double vn = sf_dot(Vc, Vc, 3 * (size_t)r);
        for (i = 0; i < qm; ++i) trace += s->Nmm[i + (size_t)i * qm];
        s->mu = trace / (np + qm);
        for (b = 0; b < r; ++b)
            for (a = 0; a < 3; ++a)
                for (c = 0; c < 3; ++c) {
                    double v = 0.0;
                    for (i = 0; i < r; ++i) v += Vc[3 * i + a] * Vc[3 * i + c];
                    s->Nmm[3 * b + a + (size_t)(3 * b + c) * qm] += s->mu * v / vn;
                }
    }
    return SUBSFM_OK;
}

/* The FREE gauge weight of the dense path: the mean diagonal of its Schur
 * complement, Dz_p (1 + lambda) - |W_p|^2 - sum_k e_kp^T A3^-1 e_kp with
 * e_kp = F_p^T t_k, i.e. (sum Dz (1 + lambda) - sum |W_p|^2 - tr(A3^-1 KF)) / np,
 * KF = sum_p F_p^T (sum_k t_k t_k^T) F_p (from sg_assemble). */
static subsfm_status sg_free_mu(const sg_system *s, double lambda, double *mu)
{
    double A3i[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 }, A3[9], tr = 0.0;
    int i;
    for (i = 0; i < 9; ++i) A3[i] = s->PtP[i] * (i % 4 == 0 ? 1.0 + lambda : 1.0);
    if (!solve_spd3(A3, A3i, 3)) return SUBSFM_ERR_RANK_DEFICIENT;
    for (i = 0; i < 9; ++i) tr += A3i[i] * s->KF[i]; /* both symmetric */
    *mu = (s->sum_dz * (1.0 + lambda) - s->sum_w2 - tr) / s->np;
    return SUBSFM_OK;
}

/* FREE: dm = S^-1 (g_m - Le Qn_Fg) without forming the 3n x 3n Schur complement
 * S = I_n (x) A3 - Le QF Le^T (QF = Qn_FF = F^T N_zz^-1 F, 9 x 9): Le = T^T (x) I3
 * (row (k, c), column (a, c): t_ka), so with QF = L L^T and U = Le L,
 * S^-1 = A^-1 + A^-1 U K^-1 U^T A^-1, K = I - L^T (TT (x) A3^-1) L (9 x 9), since
 * Le^T (I_n (x) A3^-1) Le = TT (x) A3^-1. O(n) besides 9 x 9 algebra. Reads the
 * Sherman-Morrison-updated Q; writes s->dm. */
static subsfm_status sg_free_motion_step(sg_system *s, double lambda)
{
    enum { RC = 11, IG = 10 };
    const int n = s->n;
    double A3[9], A3i[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 }, L[81], K[81], v9[9], w9[9];
    int i, j, k, a, c, d;
    for (i = 0; i < 9; ++i) A3[i] = s->PtP[i] * (i % 4 == 0 ? 1.0 + lambda : 1.0);
    if (!solve_spd3(A3, A3i, 3)) return SUBSFM_ERR_RANK_DEFICIENT;
    for (j = 0; j < 9; ++j)
        for (i = 0; i < 9; ++i) L[i + 9 * j] = s->Q[i + RC * j];
    if (sf_cholesky(9, L, 9) != SUBSFM_OK) return SUBSFM_ERR_RANK_DEFICIENT;
    for (j = 0; j < 9; ++j)
        for (i = j + 1; i < 9; ++i) L[j + 9 * i] = 0.0; /* the strict upper triangle held QF */
    /* K = I - L^T M9 L, M9[(a,c),(b,d)] = TT_ab A3i_cd */
    {
        double ML[81];
        for (j = 0; j < 9; ++j) {
            /* column j of L as the 3 x 3 matrix L_j(b, d): M9 L_j = TT L_j A3i (A3i symmetric) */
            const double *Lj = L + 9 * j;
            double TL[9];
            for (a = 0; a < 3; ++a)
                for (d = 0; d < 3; ++d)
                    TL[3 * a + d] = s->TT[a] * Lj[d] + s->TT[a + 3] * Lj[3 + d] + s->TT[a + 6] * Lj[6 + d];
            for (a = 0; a < 3; ++a)
                for (c = 0; c < 3; ++c)
                    ML[(3 * a + c) + 9 * j] = TL[3 * a] * A3i[3 * c] + TL[3 * a + 1] * A3i[1 + 3 * c] + TL[3 * a + 2] * A3i[2 + 3 * c];
        }
        for (j = 0; j < 9; ++j)
            for (i = j; i < 9; ++i) {
                double acc = 0.0;
                for (k = 0; k < 9; ++k) acc += L[k + 9 * i] * ML[k + 9 * j];
                K[i + 9 * j] = (i == j ? 1.0 : 0.0) - acc;
            }
    }
    if (sf_cholesky(9, K, 9) != SUBSFM_OK) return SUBSFM_ERR_RANK_DEFICIENT;
    /* y1 = A^-1 (g_m - Le Qn_Fg), block k: A3i (g_k - sum_a t_ka Qn_Fg(a, .)) */
    for (k = 0; k < n; ++k) {
        const double *tk = s->Tw + 3 * k;
        double r[3];
        for (c = 0; c < 3; ++c)
            r[c] = s->gm[3 * k + c] - (tk[0] * s->Q[c + RC * IG] + tk[1] * s->Q[3 + c + RC * IG] + tk[2] * s->Q[6 + c + RC * IG]);
        for (c = 0; c < 3; ++c) s->dm[3 * k + c] = A3i[c] * r[0] + A3i[c + 3] * r[1] + A3i[c + 6] * r[2];
    }
    /* w = K^-1 L^T Le^T y1, then dm = y1 + A^-1 Le L w */
    for (i = 0; i < 9; ++i) v9[i] = 0.0;
    for (k = 0; k < n; ++k)
        for (a = 0; a < 3; ++a)
            for (c = 0; c < 3; ++c) v9[3 * a + c] += s->Tw[3 * k + a] * s->dm[3 * k + c];
    for (i = 0; i < 9; ++i) {
        double acc = 0.0;
        for (k = 0; k < 9; ++k) acc += L[k + 9 * i] * v9[k];
        w9[i] = acc;
    }
    (void)sf_cholesky_solve(9, 1, K, 9, w9, 9);
    for (i = 0; i < 9; ++i) {
        double acc = 0.0;
        for (k = 0; k <= i; ++k) acc += L[i + 9 * k] * w9[k];
        v9[i] = acc;
    }
    for (k = 0; k < n; ++k) {
        const double *tk = s->Tw + 3 * k;
        double r[3];
        for (c = 0; c < 3; ++c) r[c] = tk[0] * v9[c] + tk[1] * v9[3 + c] + tk[2] * v9[6 + c];
        for (c = 0; c < 3; ++c) s->dm[3 * k + c] += A3i[c] * r[0] + A3i[c + 3] * r[1] + A3i[c + 6] * r[2];
    }
    return SUBSFM_OK;
}

/* The damped step delta = [dz; dm] of the assembled system. */
static subsfm_status sg_solve(sg_system *s, double *delta, double lambda)
{
    enum { RC = 11, IU = 9, IG = 10 }; /* rest columns F (0..8), u, g_z */
    const int np = s->np, qm = s->qm;
    double *uc = s->Z + (size_t)18 * np, mu = s->mu, den, coef, phi9[9], qu[RC];
    int p, i, j;
    subsfm_status st;
    if (s->mode == SF_SB_REFIT_FREE) {
        st = sg_free_mu(s, lambda, &mu);
        if (st != SUBSFM_OK) return st;
    }
    /* the damped diagonal Delta, and Z := Delta^-1/2 Z */
    for (p = 0; p < np; ++p) {
        double dl, h = 0.0;
        if (s->dh[p] == 0.0) continue; /* left out at an earlier damping */
        if (s->Dz[p] > SB_UNOBSERVED * s->dzmax) {
            double u = uc[p] / s->dh[p];
            dl = s->mode == SF_SB_REFIT_FREE ? s->Dz[p] * (1.0 + lambda)
                                             : s->Dz[p] + lambda * (s->Dz[p] - s->w2[p] + mu * u * u);
            h = dl > 0.0 ? 1.0 / sqrt(dl) : 0.0;
        }
        if (h != s->dh[p]) {
            double ratio = h / s->dh[p];
            for (j = 0; j < SG_Z; ++j) s->Z[p + (size_t)j * np] *= ratio;
            s->dh[p] = h;
        }
    }
    sf_syrk_lower('T', SG_Z, np, 1.0, s->Z, np, 0.0, s->H, SG_Z);
    /* C = I - W'^T Delta^-1 W' */
    for (j = 0; j < 9; ++j)
        for (i = j; i < 9; ++i) s->C[i + 9 * j] = (i == j ? 1.0 : 0.0) - s->H[i + SG_Z * j];
    if (sf_cholesky(9, s->C, 9) != SUBSFM_OK) return SUBSFM_ERR_RANK_DEFICIENT;
    /* X = C^-1 H_w,rest; Q = H_rest,rest + H_rest,w X (= rest^T M0^-1 rest) */
    for (j = 0; j < RC; ++j)
        for (i = 0; i < 9; ++i) s->X[i + 9 * j] = s->H[(9 + j) + SG_Z * i];
    (void)sf_cholesky_solve(9, RC, s->C, 9, s->X, 9);
    for (j = 0; j < IG; ++j) { /* the lower triangle without Q_gg (not used), then mirrored */
        double *qj = s->Q + RC * j;
        int k;
        for (i = j; i < RC; ++i) qj[i] = s->H[(9 + i) + SG_Z * (9 + j)];
        for (k = 0; k < 9; ++k) {
            const double *hk = s->H + 9 + SG_Z * k, x = s->X[k + 9 * j];
            for (i = j; i < RC; ++i) qj[i] += hk[i] * x;
        }
        for (i = j + 1; i < RC; ++i) s->Q[j + RC * i] = qj[i];
    }
    /* Sherman-Morrison for + mu u u^T: Qn = Q - mu Q_.u Q_u. / (1 + mu Q_uu) */
    den = 1.0 + mu * s->Q[IU + RC * IU];
    if (!(den > 0.0)) return SUBSFM_ERR_RANK_DEFICIENT;
    for (i = 0; i < RC; ++i) qu[i] = s->Q[i + RC * IU];
    for (j = 0; j < RC; ++j)
        for (i = 0; i < RC; ++i) s->Q[i + RC * j] -= mu * qu[i] * qu[j] / den;
    if (s->mode == SF_SB_REFIT_FREE) {
        st = sg_free_motion_step(s, lambda);
        if (st != SUBSFM_OK) return st;
    } else {
        /* S = N_mm (damped) - Le Qn_FF Le^T (lower half), rhs = g_m - Le Qn_Fg; T1 = Le Qn_F. */
        memset(s->T1, 0, sizeof(double) * 10 * (size_t)qm);
        for (j = 0; j < 10; ++j) {
            double *tj = s->T1 + (size_t)j * qm;
            int k;
            for (k = 0; k < 9; ++k) {
                const double *lk = s->Le + (size_t)k * qm, v = s->Q[k + RC * (j < 9 ? j : IG)];
                for (i = 0; i < qm; ++i) tj[i] += lk[i] * v;
            }
        }
        for (j = 0; j < qm; ++j) {
            double *sj = s->S + (size_t)j * qm;
            int k;
            for (i = j; i < qm; ++i) sj[i] = s->Nmm[i + (size_t)j * qm];
            sj[j] *= 1.0 + lambda;
            for (k = 0; k < 9; ++k) {
                const double *tk = s->T1 + (size_t)k * qm, l = s->Le[j + (size_t)k * qm];
                for (i = j; i < qm; ++i) sj[i] -= tk[i] * l;
            }
            s->dm[j] = s->gm[j] - s->T1[j + (size_t)9 * qm];
        }
        st = sf_cholesky(qm, s->S, qm);
        if (st == SUBSFM_OK) st = sf_cholesky_solve(qm, 1, s->S, qm, s->dm, qm);
        if (st != SUBSFM_OK) return st;
    }
    /* dz = N_zz^-1 (g_z - E dm), E dm = vec(F) . phi9 with phi9 = Le^T dm:
     * Delta^-1/2 Z [v; -phi9; -coef; 1] */
    if (s->mode == SF_SB_REFIT_FREE) {
        int k, a, c;
        for (j = 0; j < 9; ++j) phi9[j] = 0.0;
        for (k = 0; k < s->n; ++k)
            for (a = 0; a < 3; ++a)
                for (c = 0; c < 3; ++c) phi9[3 * a + c] += s->Tw[3 * k + a] * s->dm[3 * k + c];
    } else {
        for (j = 0; j < 9; ++j) phi9[j] = sf_dot(s->Le + (size_t)j * qm, s->dm, qm);
    }
    coef = s->Q[IU + RC * IG];
    for (j = 0; j < 9; ++j) coef -= s->Q[IU + RC * j] * phi9[j];
    coef *= mu; /* mu u^T M0^-1 x / (1 + mu u^T M0^-1 u): Qn's u row is Q's over den */
    for (i = 0; i < 9; ++i) {
        double v = s->X[i + 9 * IG] - coef * s->X[i + 9 * IU];
        for (j = 0; j < 9; ++j) v -= s->X[i + 9 * j] * phi9[j];
        s->coef[i] = v;
        s->coef[9 + i] = -phi9[i];
    }
    s->coef[18] = -coef;
    s->coef[19] = 1.0;
    memset(delta, 0, sizeof(double) * np);
    for (j = 0; j < SG_Z; ++j) {
        const double *zc = s->Z + (size_t)j * np, cv = s->coef[j];
        for (p = 0; p < np; ++p) delta[p] += zc[p] * cv;
    }
    for (p = 0; p < np; ++p) delta[p] *= s->dh[p];
    memcpy(delta + np, s->dm, sizeof(double) * qm);
    return SUBSFM_OK;
}

static subsfm_status refit_run(double *zeta, double *V, double *M, double *Tw, double *cost, int mode, int r,
                               int steps, double floor_ratio, const double *A, const double *q1,
                               const double *xs, const double *ys, int np, int n, double *scratch,
                               size_t scratch_doubles)
{
    const int q = refit_nparams(np, n, mode, r);
    size_t need = 0;
    double *delta, *theta, *theta_n, *f, *Tn;
    double lambda = 0.0, F, floor = 0.0;
    sg_system sys;
    int step, i, ov = 0; /* sf_sb_refit_scratch has checked the sizes */
    subsfm_status st = sf_sb_refit_scratch(np, n, mode, r, &need);
    if (st != SUBSFM_OK) return st;
    if (scratch_doubles < need) return SUBSFM_ERR_INTERNAL;
    if (floor_ratio > 0.0) {
        if (mode != SF_SB_REFIT_BASIS) return SUBSFM_ERR_INTERNAL;
        for (i = 0; i < np; ++i) floor += zeta[i];
        floor *= floor_ratio / np;
        if (!(floor > 0.0) || !isfinite(floor)) return SUBSFM_ERR_DEGENERATE;
    }
    memset(&sys, 0, sizeof sys);
    sg_layout(&sys, scratch, structured_doubles(np, n, mode, r, &ov), np, n, mode, r);
    delta = scratch + structured_doubles(np, n, mode, r, &ov);
    theta = delta + q;
    theta_n = theta + q;
    f = theta_n + q;
    Tn = f + 2 * (size_t)np;

    memcpy(theta, zeta, sizeof(double) * np);
    for (i = 0; i < np && floor > 0.0; ++i) /* a start below the bound: projected onto it */
        if (!(theta[i] >= floor)) theta[i] = floor;
    if (mode == SF_SB_REFIT_FREE) {
        memcpy(theta + np, M, sizeof(double) * 3 * (size_t)n);
    } else {
        memcpy(theta + np, V, sizeof(double) * 3 * (size_t)r);
        memcpy(theta + np + 3 * r, M, sizeof(double) * (size_t)r * n);
    }
    theta_to_tw(Tw, theta, np, n, mode, r);
    F = sf_sb_cost(theta, Tw, A, q1, xs, ys, np, n, f);
    if (!isfinite(F)) return SUBSFM_ERR_NO_CONVERGENCE;

    for (step = 0; step < steps && F > 0.0; ++step) {
        double Fprev = F;
        int tries, accepted = 0;
        st = sg_assemble(&sys, theta, Tw, r, A, q1, xs, ys);
        if (st != SUBSFM_OK) return st;
        for (tries = 0; tries < 7 && !accepted; ++tries) {
            double Fn;
            st = sg_solve(&sys, delta, lambda);
            if (st == SUBSFM_ERR_RANK_DEFICIENT) { lambda = lambda > 0.0 ? lambda * 10.0 : 1e-6; continue; }
            if (st != SUBSFM_OK) return st;
            for (i = 0; i < q; ++i) theta_n[i] = theta[i] + delta[i];
            for (i = 0; i < np && floor > 0.0; ++i) /* the projection onto the bound */
                if (!(theta_n[i] >= floor)) theta_n[i] = floor;
            theta_to_tw(Tn, theta_n, np, n, mode, r);
            Fn = sf_sb_cost(theta_n, Tn, A, q1, xs, ys, np, n, f);
            if (Fn < F) { /* the safeguard: keep a step only when it lowers the cost */
                memcpy(theta, theta_n, sizeof(double) * q);
                memcpy(Tw, Tn, sizeof(double) * 3 * (size_t)n);
                F = Fn;
                accepted = 1;
                lambda = lambda > 1e-9 ? lambda * 0.1 : 0.0;
            } else {
                lambda = lambda > 0.0 ? lambda * 10.0 : 1e-6;
            }
        }
        if (!accepted || Fprev - F <= 1e-9 * Fprev) break; /* the next step would gain < 1e-18 */
    }
    memcpy(zeta, theta, sizeof(double) * np);
    if (mode == SF_SB_REFIT_FREE) {
        memcpy(M, theta + np, sizeof(double) * 3 * (size_t)n);
    } else {
        memcpy(V, theta + np, sizeof(double) * 3 * (size_t)r);
        memcpy(M, theta + np + 3 * r, sizeof(double) * (size_t)r * n);
    }
    *cost = F;
    return SUBSFM_OK;
}

subsfm_status sf_sb_refit(double *zeta, double *V, double *M, double *Tw, double *cost, int mode, int r,
                          int steps, const double *A, const double *q1, const double *xs,
                          const double *ys, int np, int n, double *scratch, size_t scratch_doubles)
{
    return refit_run(zeta, V, M, Tw, cost, mode, r, steps, 0.0, A, q1, xs, ys, np, n, scratch,
                     scratch_doubles);
}

subsfm_status sf_sb_refit_floor(double *zeta, double *V, double *M, double *Tw, double *cost, int r,
                                int steps, double floor_ratio, const double *A, const double *q1,
                                const double *xs, const double *ys, int np, int n, double *scratch,
                                size_t scratch_doubles)
{
    if (!(floor_ratio > 0.0 && floor_ratio < 1.0)) return SUBSFM_ERR_INTERNAL;
    return refit_run(zeta, V, M, Tw, cost, SF_SB_REFIT_BASIS, r, steps, floor_ratio, A, q1, xs, ys, np, n,
                     scratch, scratch_doubles);
}

subsfm_status sf_sb_normalise_scale(double *zeta, double *Tw, int np, int n)
{
    double mean = 0.0;
    int p, k;
    for (p = 0; p < np; ++p) mean += zeta[p];
    mean /= np;
    if (!(mean > 0.0) || !isfinite(mean)) return SUBSFM_ERR_DEGENERATE;
    for (p = 0; p < np; ++p) zeta[p] /= mean;
    for (k = 0; k < 3 * n; ++k) Tw[k] *= mean;
    return SUBSFM_OK;
}

double sf_sb_change(const double *Ra, const double *Rb, const double *Ta, const double *Tb,
                    const double *za, const double *zb, int np, int nf)
{
    double worst = 0.0, dt = 0.0, nt = 0.0, dz = 0.0, nz = 0.0;
    int i, k, p;
    for (i = 1; i < nf; ++i) {
        double Rd[9], ang;
        sf_mat3_mul_a_bt(Rd, Ra + 9 * i, Rb + 9 * i);
        ang = sf_rotation_angle(Rd);
        if (!(ang <= worst)) worst = ang;
    }
    for (k = 0; k < 3 * (nf - 1); ++k) {
        dt += (Ta[k] - Tb[k]) * (Ta[k] - Tb[k]);
        nt += Tb[k] * Tb[k];
    }
    for (p = 0; p < np; ++p) {
        dz += (za[p] - zb[p]) * (za[p] - zb[p]);
        nz += zb[p] * zb[p];
    }
    if (nt > 0.0 && !(sqrt(dt / nt) <= worst)) worst = sqrt(dt / nt);
    if (nz > 0.0 && !(sqrt(dz / nz) <= worst)) worst = sqrt(dz / nz);
    return worst;
}

double sf_sb_reprojection_rms(const double *x, int np, int nf, const double *R, const double *T,
                              const double *zeta)
{
    double sum = 0.0;
    int i, p, a;
    if (nf < 2) return 0.0;
    for (i = 1; i < nf; ++i) {
        const double *xi = x + (size_t)i * np * 2, *Ti = T + 3 * (i - 1);
        for (p = 0; p < np; ++p) {
            double v[3] = { x[2 * p], x[2 * p + 1], 1.0 }, w[3];
            for (a = 0; a < 3; ++a) v[a] -= Ti[a] * zeta[p];
            sf_mat3_apply(w, R + 9 * i, v);
            if (!(w[2] > 0.0)) { sum += 1e6; continue; }
            {
                double ex = w[0] / w[2] - xi[2 * p], ey = w[1] / w[2] - xi[2 * p + 1];
                sum += ex * ex + ey * ey;
            }
        }
    }
    return sqrt(sum / ((double)(nf - 1) * np));
}
