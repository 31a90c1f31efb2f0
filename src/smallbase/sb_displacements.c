/* sb_displacements.c - the displacement matrix D (2) and its correction, the
 * whitening W, the annihilator H of the rotational flows Psi (3) applied by
 * its reflectors, and the factorization of A = P D W (4). */
#include "smallbase/sb_internal.h"
#include "core/linalg.h"
#include <math.h>
#include <string.h>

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
    /* one pass for the three dot products, one for the update; two columns
     * at a time (six independent sums, each in the order of one column's) */
    const size_t m = (size_t)2 * np;
    const double *qa = q1, *qb = q1 + m, *qc = q1 + 2 * m;
    int j;
    size_t r;
    for (j = 0; j + 2 <= k; j += 2) {
        double *v = V + (size_t)j * m, *u = v + m;
        double pa = 0.0, pb = 0.0, pc = 0.0, ua = 0.0, ub = 0.0, uc = 0.0;
        for (r = 0; r < m; ++r) {
            pa += qa[r] * v[r];
            pb += qb[r] * v[r];
            pc += qc[r] * v[r];
            ua += qa[r] * u[r];
            ub += qb[r] * u[r];
            uc += qc[r] * u[r];
        }
        for (r = 0; r < m; ++r) {
            v[r] -= pa * qa[r] + pb * qb[r] + pc * qc[r];
            u[r] -= ua * qa[r] + ub * qb[r] + uc * qc[r];
        }
    }
    for (; j < k; ++j) {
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
