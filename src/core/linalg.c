/* linalg.c - the LAPACK layer: argument checks, workspace queries, info mapping.
 * Only column-major LAPACKE_*_work entry points: they neither allocate nor print.
 * Every path whose bits depend on the BLAS thread count goes to the library's
 * own kernels (kernels.h); what stays on LAPACK is listed in linalg.h. */
#include "linalg.h"
#include "kernels.h"
#include <lapacke.h>
#include <float.h>
#include <limits.h>
#include <math.h>
#include <string.h>

/* Fault injection, for test builds only (-DSUBSFM_FAULT_INJECTION, built by
 * make check-fuzz): while sf_fault_countdown > 0 every call of a kernel that
 * can fail counts it down, and the call that brings it to zero fails the way
 * the kernel really can (an SVD or eigen-decomposition that does not
 * converge, a rank-deficient or indefinite matrix), so that every caller's
 * handling of those statuses is exercised. The library proper has no such
 * state. */
#ifdef SUBSFM_FAULT_INJECTION
long sf_fault_countdown = 0;
static int injected_fault(void) { return sf_fault_countdown > 0 && --sf_fault_countdown == 0; }
#define SF_FAULT_POINT(status) do { if (injected_fault()) return (status); } while (0)
#else
#define SF_FAULT_POINT(status) ((void)0)
#endif

/* The library passes int where LAPACK wants lapack_int. */
typedef char sf_lapack_int_is_int[(sizeof(lapack_int) == sizeof(int)) ? 1 : -1];

static int max_int(int a, int b) { return a > b ? a : b; }
static int min_int(int a, int b) { return a < b ? a : b; }

static subsfm_status status_from_info(lapack_int info)
{
    if (info == 0) return SUBSFM_OK;
    return info < 0 ? SUBSFM_ERR_INTERNAL : SUBSFM_ERR_LAPACK;
}

/* Workspace lengths are the library's own closed forms, not LAPACK's lwork =
 * -1 answers, so that a workspace size is the same on every LAPACK build and
 * can be written in the header as a formula (SUBSFM_*_WORKSPACE_MAX). Each is
 * LAPACK 3.11's optimal length for a block size SF_LAPACK_NB (reference
 * ilaenv's 32 for dgeqrf, dormqr, dsytrd, dgebrd, dgelqf): at least every
 * minimum LAPACK documents, and at least the query of reference LAPACK 3.11
 * and OpenBLAS 0.3.21 (x86-64 and aarch64), checked over a grid of shapes and
 * jobs. A LAPACK that wants larger blocks runs with smaller ones: the same
 * answer to rounding, at most a little slower. */
#define SF_LAPACK_NB 32
#define SF_LAPACK_TSIZE 4160 /* dormqr's T: (NBMAX + 1) NBMAX, NBMAX = 64 */

/* A length beyond LAPACK's int is a size the library cannot index: a count
 * out of range (SUBSFM_ERR_BAD_SIZE), not a size_t overflow. */
static subsfm_status lwork_fits(double length, size_t *lwork)
{
    if (length > (double)INT_MAX) return SUBSFM_ERR_BAD_SIZE;
    *lwork = (size_t)length;
    return SUBSFM_OK;
}

static int lwork_ok(size_t lwork, int minimum) { return lwork >= (size_t)minimum && lwork <= (size_t)INT_MAX; }

static int is_job(char c, const char *allowed)
{
    for (; *allowed; ++allowed)
        if (c == *allowed) return 1;
    return 0;
}

static int svd_min_lwork(int m, int n)
{
    int mn = min_int(m, n);
    return max_int(1, max_int(3 * mn + max_int(m, n), 5 * mn));
}

/* dgesvd's paths (m >= n; m < n mirrors): QR or LQ first, then dgebrd,
 * dorgbr and dbdsqr, 5 mn + 3 mn NB in all; a copy of the triangle (2 mn^2
 * for the paths that keep two) unless the long side's factor is not wanted;
 * m n more for it overwriting A ('O'); dorgqr of the full m x m Q ('A'). */
/* The own Jacobi SVD computes thin factors: 'A' only where it is the thin
 * one; and its workspace (2 min(m,n)^2 doubles and, for a wide a, a copy of
 * it) must fit LAPACK's int, as LAPACK's own does, else dgesvd is called. */
static int svd_is_own(char jobu, char jobvt, int m, int n)
{
    return (jobu == 'N' || jobu == 'S' || (jobu == 'A' && m <= n)) &&
           (jobvt == 'N' || jobvt == 'S' || (jobvt == 'A' && n <= m)) &&
           sf_kernel_svd_lwork(m, n) <= (size_t)INT_MAX;
}

subsfm_status sf_svd_lwork(char jobu, char jobvt, int m, int n, size_t *lwork)
{
    double mn = min_int(m, n), mx = max_int(m, n), length;
    char long_job = m >= n ? jobu : jobvt;
    if (m < 0 || n < 0 || !is_job(jobu, "ASON") || !is_job(jobvt, "ASON") || (jobu == 'O' && jobvt == 'O'))
        return SUBSFM_ERR_INTERNAL;
    if (m == 0 || n == 0) { *lwork = 1; return SUBSFM_OK; }
    length = 5.0 * mn + 3.0 * mn * SF_LAPACK_NB;
    if (long_job != 'N') length += 2.0 * mn * mn;
    if (long_job == 'O') length += mn * mx + mn;
    if (long_job == 'A') length += mx * SF_LAPACK_NB;
    if (length < svd_min_lwork(m, n)) length = svd_min_lwork(m, n);
    if (svd_is_own(jobu, jobvt, m, n) && (double)sf_kernel_svd_lwork(m, n) > length)
        length = (double)sf_kernel_svd_lwork(m, n);
    return lwork_fits(length, lwork);
}

subsfm_status sf_svd(char jobu, char jobvt, int m, int n, double *a, int lda, double *s, double *u,
                     int ldu, double *vt, int ldvt, double *work, size_t lwork)
{
    int mn = min_int(m, n);
    int ucols_ok, vt_ok;
    if (m < 0 || n < 0 || !is_job(jobu, "ASON") || !is_job(jobvt, "ASON") || (jobu == 'O' && jobvt == 'O'))
        return SUBSFM_ERR_INTERNAL;
    if (m == 0 || n == 0) return SUBSFM_OK;
    ucols_ok = (jobu == 'N' || jobu == 'O') || (u != NULL && ldu >= max_int(1, m));
    vt_ok = (jobvt == 'N' || jobvt == 'O') ||
            (vt != NULL && ldvt >= max_int(1, jobvt == 'A' ? n : mn));
    if (a == NULL || s == NULL || work == NULL || lda < max_int(1, m) || !ucols_ok || !vt_ok ||
        !lwork_ok(lwork, svd_min_lwork(m, n)))
        return SUBSFM_ERR_INTERNAL;
    SF_FAULT_POINT(SUBSFM_ERR_LAPACK);
    if (svd_is_own(jobu, jobvt, m, n)) {
        if (lwork < sf_kernel_svd_lwork(m, n)) return SUBSFM_ERR_INTERNAL;
        return sf_kernel_svd(jobu != 'N', jobvt != 'N', m, n, a, lda, s, u, ldu, vt, ldvt, work)
                   ? SUBSFM_OK : SUBSFM_ERR_LAPACK;
    }
    {
        double du = 0.0, dv = 0.0;
        if (u == NULL) { u = &du; ldu = max_int(1, m); }
        if (vt == NULL) { vt = &dv; ldvt = max_int(1, n); }
        return status_from_info(LAPACKE_dgesvd_work(LAPACK_COL_MAJOR, jobu, jobvt, m, n, a, lda, s,
                                                    u, ldu, vt, ldvt, work, (lapack_int)lwork));
    }
}

/* dgeqrf: n NB. */
subsfm_status sf_qr_lwork(int m, int n, size_t *lwork)
{
    if (m < 0 || n < 0) return SUBSFM_ERR_INTERNAL;
    if (m == 0 || n == 0) { *lwork = 1; return SUBSFM_OK; }
    return lwork_fits((double)n * SF_LAPACK_NB, lwork);
}

subsfm_status sf_qr(int m, int n, double *a, int lda, double *tau, double *work, size_t lwork)
{
    if (m < 0 || n < 0) return SUBSFM_ERR_INTERNAL;
    if (m == 0 || n == 0) return SUBSFM_OK;
    if (a == NULL || tau == NULL || work == NULL || lda < max_int(1, m) || !lwork_ok(lwork, max_int(1, n)))
        return SUBSFM_ERR_INTERNAL;
    if (m >= n) {
        sf_kernel_qr(m, n, a, lda, tau);
        return SUBSFM_OK;
    }
    return status_from_info(LAPACKE_dgeqrf_work(LAPACK_COL_MAJOR, m, n, a, lda, tau, work, (lapack_int)lwork));
}

static int qr_apply_args_ok(char side, char trans, int m, int n, int k)
{
    int nq = side == 'L' ? m : n;
    return (side == 'L' || side == 'R') && (trans == 'N' || trans == 'T') && m >= 0 && n >= 0 &&
           k >= 0 && k <= nq;
}

/* dormqr: nw NB + TSIZE, nw the side of C that Q does not act on. */
subsfm_status sf_qr_apply_lwork(char side, char trans, int m, int n, int k, size_t *lwork)
{
    if (!qr_apply_args_ok(side, trans, m, n, k)) return SUBSFM_ERR_INTERNAL;
    if (m == 0 || n == 0 || k == 0) { *lwork = 1; return SUBSFM_OK; }
    return lwork_fits((double)(side == 'L' ? n : m) * SF_LAPACK_NB + SF_LAPACK_TSIZE, lwork);
}

subsfm_status sf_qr_apply(char side, char trans, int m, int n, int k, const double *a, int lda,
                          const double *tau, double *c, int ldc, double *work, size_t lwork)
{
    int nq;
    if (!qr_apply_args_ok(side, trans, m, n, k)) return SUBSFM_ERR_INTERNAL;
    if (m == 0 || n == 0 || k == 0) return SUBSFM_OK;
    nq = side == 'L' ? m : n;
    if (a == NULL || tau == NULL || c == NULL || work == NULL || lda < max_int(1, nq) ||
        ldc < max_int(1, m) || !lwork_ok(lwork, max_int(1, side == 'L' ? n : m)))
        return SUBSFM_ERR_INTERNAL;
    sf_kernel_qr_apply(side == 'L', trans == 'T', m, n, k, a, lda, tau, c, ldc);
    return SUBSFM_OK;
}

/* dsyev: (NB + 2) n for dsytrd (above its minimum 3 n - 1). */
subsfm_status sf_sym_eig_lwork(char jobz, int n, size_t *lwork)
{
    if (n < 0 || (jobz != 'N' && jobz != 'V')) return SUBSFM_ERR_INTERNAL;
    if (n == 0) { *lwork = 1; return SUBSFM_OK; }
    return lwork_fits((SF_LAPACK_NB + 2.0) * n, lwork);
}

/* One Jacobi rotation in the (p, q) plane that zeroes A_pq of the symmetric
 * n x n matrix A (full storage, ld n), accumulated into V when V is given:
 * t = tan of the rotation angle, the smaller root of t^2 + 2 theta t - 1 = 0
 * with theta = (a_qq - a_pp) / (2 a_pq). */
static void jacobi_rotate(double *A, double *V, int n, int p, int q)
{
    const double apq = A[p + q * n], theta = (A[q + q * n] - A[p + p * n]) / (2.0 * apq);
    double t, c, sn;
    int k;
    if (fabs(theta) < 1e150)
        t = 1.0 / (fabs(theta) + sqrt(1.0 + theta * theta));
    else
        t = 0.5 / fabs(theta);
    if (theta < 0.0) t = -t;
    c = 1.0 / sqrt(1.0 + t * t);
    sn = t * c;
    for (k = 0; k < n; ++k) { /* columns p, q */
        const double akp = A[k + p * n], akq = A[k + q * n];
        A[k + p * n] = c * akp - sn * akq;
        A[k + q * n] = sn * akp + c * akq;
    }
    for (k = 0; k < n; ++k) { /* rows p, q */
        const double apk = A[p + k * n], aqk = A[q + k * n];
        A[p + k * n] = c * apk - sn * aqk;
        A[q + k * n] = sn * apk + c * aqk;
    }
    A[p + q * n] = A[q + p * n] = 0.0;
    if (V != NULL)
        for (k = 0; k < n; ++k) {
            const double vkp = V[k + p * n], vkq = V[k + q * n];
            V[k + p * n] = c * vkp - sn * vkq;
            V[k + q * n] = sn * vkp + c * vkq;
        }
}

/* dsyev's answer for n <= SF_SMALL_EIG by cyclic Jacobi sweeps: an
 * off-diagonal entry below half an ulp of sqrt(|a_pp a_qq|) is dropped (the
 * eigenvalues are then accurate to working precision), an exact one is
 * rotated away. Returns 0 (a then untouched) when the matrix is not finite or
 * the sweeps do not settle, so that the tridiagonal QL kernel decides. */
static int sym_eig_jacobi(char jobz, int n, double *a, int lda, double *w)
{
    double A[SF_SMALL_EIG * SF_SMALL_EIG], V[SF_SMALL_EIG * SF_SMALL_EIG];
    int i, j, p, q, sweep, done = 0;
    for (j = 0; j < n; ++j)
        for (i = 0; i <= j; ++i) {
            const double v = a[i + (size_t)j * lda]; /* the upper triangle, as dsyev 'U' */
            if (!isfinite(v)) return 0;
            A[i + j * n] = A[j + i * n] = v;
        }
    for (j = 0; j < n * n; ++j) V[j] = 0.0;
    for (j = 0; j < n; ++j) V[j + j * n] = 1.0;
    for (sweep = 0; sweep < 60 && !done; ++sweep) {
        done = 1;
        for (p = 0; p < n - 1; ++p)
            for (q = p + 1; q < n; ++q) {
                const double apq = A[p + q * n];
                if (apq == 0.0) continue;
                if (fabs(apq) <= 0.5 * DBL_EPSILON * sqrt(fabs(A[p + p * n]) * fabs(A[q + q * n]))) {
                    A[p + q * n] = A[q + p * n] = 0.0;
                    continue;
                }
                done = 0;
                jacobi_rotate(A, jobz == 'V' ? V : NULL, n, p, q);
            }
    }
    if (!done) return 0;
    for (j = 0; j < n; ++j) w[j] = A[j + j * n];
    for (j = 0; j < n - 1; ++j) { /* ascending, the vectors with their values */
        int kmin = j;
        for (i = j + 1; i < n; ++i)
            if (w[i] < w[kmin]) kmin = i;
        if (kmin != j) {
            const double t = w[j];
            w[j] = w[kmin];
            w[kmin] = t;
            for (i = 0; i < n; ++i) {
                const double v = V[i + j * n];
                V[i + j * n] = V[i + kmin * n];
                V[i + kmin * n] = v;
            }
        }
    }
    if (jobz == 'V')
        for (j = 0; j < n; ++j)
            for (i = 0; i < n; ++i) a[i + (size_t)j * lda] = V[i + j * n];
    return 1;
}

subsfm_status sf_sym_eig(char jobz, int n, double *a, int lda, double *w, double *work, size_t lwork)
{
    if (n < 0 || (jobz != 'N' && jobz != 'V')) return SUBSFM_ERR_INTERNAL;
    if (n == 0) return SUBSFM_OK;
    if (a == NULL || w == NULL || work == NULL || lda < max_int(1, n) || !lwork_ok(lwork, max_int(1, 3 * n - 1)))
        return SUBSFM_ERR_INTERNAL;
    SF_FAULT_POINT(SUBSFM_ERR_LAPACK);
    if (n <= SF_SMALL_EIG && sym_eig_jacobi(jobz, n, a, lda, w)) return SUBSFM_OK;
    return sf_kernel_sym_eig(jobz == 'V', n, a, lda, w, work) ? SUBSFM_OK : SUBSFM_ERR_LAPACK;
}

static int lstsq_min_lwork(int m, int n, int nrhs)
{
    int mn = min_int(m, n);
    return max_int(1, mn + max_int(mn, nrhs));
}

/* dgels: mn + max(mn, nrhs) NB. */
subsfm_status sf_lstsq_lwork(int m, int n, int nrhs, size_t *lwork)
{
    int mn = min_int(m, n);
    if (m < 0 || n < 0 || nrhs < 0) return SUBSFM_ERR_INTERNAL;
    if (m == 0 || n == 0 || nrhs == 0) { *lwork = 1; return SUBSFM_OK; }
    return lwork_fits(mn + (double)max_int(mn, nrhs) * SF_LAPACK_NB, lwork);
}

/* dgels's answer for n <= SF_SMALL_LSTSQ columns: Householder QR, each
 * reflector applied at once to the later columns and to B (so that rows
 * n..m of B hold the residual's components, as dgels leaves them), then
 * R X = (Q^T B)(0:n). A column whose remaining part is exactly zero is
 * RANK_DEFICIENT, as a zero diagonal of dgels's R. */
static subsfm_status lstsq_small(int m, int n, int nrhs, double *a, int lda, double *b, int ldb)
{
    int i, j, k;
    for (j = 0; j < n; ++j) {
        double *aj = a + (size_t)j * lda, scale = 0.0, ss = 0.0, norm, alpha, v0, vtv;
        for (i = j; i < m; ++i)
            if (fabs(aj[i]) > scale) scale = fabs(aj[i]);
        if (!(scale > 0.0)) return SUBSFM_ERR_RANK_DEFICIENT; /* also NaN */
        for (i = j; i < m; ++i) ss += (aj[i] / scale) * (aj[i] / scale);
        norm = scale * sqrt(ss);
        alpha = aj[j] >= 0.0 ? -norm : norm; /* the new diagonal, of the sign that avoids cancellation */
        v0 = aj[j] - alpha;                  /* reflector v = (v0, a_j+1..m), H = I - 2 v v^T / v^T v */
        vtv = 2.0 * norm * fabs(v0); /* = v0^2 + norm^2 - a_jj^2, as |v0| = |a_jj| + norm */
        for (k = j + 1; k < n + nrhs; ++k) {
            double *x = k < n ? a + (size_t)k * lda : b + (size_t)(k - n) * ldb, d = v0 * x[j], f;
            for (i = j + 1; i < m; ++i) d += aj[i] * x[i];
            f = 2.0 * d / vtv;
            x[j] -= f * v0;
            for (i = j + 1; i < m; ++i) x[i] -= f * aj[i];
        }
        aj[j] = alpha;
    }
    for (k = 0; k < nrhs; ++k) {
        double *x = b + (size_t)k * ldb;
        for (j = n - 1; j >= 0; --j) {
            double sum = x[j];
            for (i = j + 1; i < n; ++i) sum -= a[j + (size_t)i * lda] * x[i];
            x[j] = sum / a[j + (size_t)j * lda];
        }
    }
    return SUBSFM_OK;
}

subsfm_status sf_lstsq(int m, int n, int nrhs, double *a, int lda, double *b, int ldb, double *work, size_t lwork)
{
    lapack_int info;
    if (m < 0 || n < 0 || nrhs < 0) return SUBSFM_ERR_INTERNAL;
    if (m == 0 || n == 0 || nrhs == 0) return SUBSFM_OK;
    if (a == NULL || b == NULL || work == NULL || lda < max_int(1, m) || ldb < max_int(1, max_int(m, n)) ||
        !lwork_ok(lwork, lstsq_min_lwork(m, n, nrhs)))
        return SUBSFM_ERR_INTERNAL;
    SF_FAULT_POINT(SUBSFM_ERR_RANK_DEFICIENT);
    if (n <= SF_SMALL_LSTSQ && m >= n && m <= SF_SMALL_LSTSQ_ROWS) return lstsq_small(m, n, nrhs, a, lda, b, ldb);
    info = LAPACKE_dgels_work(LAPACK_COL_MAJOR, 'N', m, n, nrhs, a, lda, b, ldb, work, (lapack_int)lwork);
    if (info > 0) return SUBSFM_ERR_RANK_DEFICIENT;
    return status_from_info(info);
}

/* L L^T = A, column by column (left-looking): column j takes the updates of
 * the earlier columns four at a time (one pass over column j per four
 * columns: contiguous loads, independent products), then is scaled by
 * 1 / l_jj. */
#if defined(__GNUC__) && (defined(__SSE2__) || defined(__aarch64__))
/* cj[i] -= (c0[i] l0 + c1[i] l1) + (c2[i] l2 + c3[i] l3) for i in [lo, n), two
 * entries per step in GCC's two-lane vectors (SSE2, NEON; unaligned moves
 * through memcpy): the same operations in the same order as the scalar loop,
 * so the same bits, in about half the instructions. */
typedef double sf_v2d __attribute__((vector_size(16)));

static void update_column4(double *cj, const double *c0, const double *c1, const double *c2,
                           const double *c3, double l0, double l1, double l2, double l3, int lo,
                           int n)
{
    const sf_v2d v0 = { l0, l0 }, v1 = { l1, l1 }, v2 = { l2, l2 }, v3 = { l3, l3 };
    int i;
    for (i = lo; i + 2 <= n; i += 2) {
        sf_v2d x, a0, a1, a2, a3;
        memcpy(&x, cj + i, sizeof x);
        memcpy(&a0, c0 + i, sizeof a0);
        memcpy(&a1, c1 + i, sizeof a1);
        memcpy(&a2, c2 + i, sizeof a2);
        memcpy(&a3, c3 + i, sizeof a3);
        x -= (a0 * v0 + a1 * v1) + (a2 * v2 + a3 * v3);
        memcpy(cj + i, &x, sizeof x);
    }
    for (; i < n; ++i) cj[i] -= (c0[i] * l0 + c1[i] * l1) + (c2[i] * l2 + c3[i] * l3);
}
#else
static void update_column4(double *cj, const double *c0, const double *c1, const double *c2,
                           const double *c3, double l0, double l1, double l2, double l3, int lo,
                           int n)
{
    int i;
    for (i = lo; i < n; ++i) cj[i] -= (c0[i] * l0 + c1[i] * l1) + (c2[i] * l2 + c3[i] * l3);
}
#endif

static subsfm_status cholesky_left_looking(int n, double *a, int lda)
{
    int i, j, k;
    for (j = 0; j < n; ++j) {
        double *cj = a + (size_t)j * lda, d;
        for (k = 0; k + 4 <= j; k += 4) {
            const double *c0 = a + (size_t)k * lda, *c1 = c0 + lda, *c2 = c1 + lda, *c3 = c2 + lda;
            update_column4(cj, c0, c1, c2, c3, c0[j], c1[j], c2[j], c3[j], j, n);
        }
        for (; k < j; ++k) {
            const double *ck = a + (size_t)k * lda, lk = ck[j];
            for (i = j; i < n; ++i) cj[i] -= ck[i] * lk;
        }
        d = cj[j];
        if (!(d > 0.0) || !isfinite(d)) return SUBSFM_ERR_RANK_DEFICIENT; /* also NaN */
        d = sqrt(d);
        cj[j] = d;
        d = 1.0 / d;
        for (i = j + 1; i < n; ++i) cj[i] *= d;
    }
    return SUBSFM_OK;
}

/* L y = b (column-oriented: each solved y_j updates the entries below it,
 * four columns per pass), then L^T x = y (each x_j a dot product of column
 * j with the solved entries, four partial sums), for one right-hand side. */
static void cholesky_solve_one(int n, const double *a, int lda, double *b)
{
    int i, j;
    for (j = 0; j + 4 <= n; j += 4) {
        const double *c0 = a + (size_t)j * lda, *c1 = c0 + lda, *c2 = c1 + lda, *c3 = c2 + lda;
        const double y0 = b[j] / c0[j];
        const double y1 = (b[j + 1] - c0[j + 1] * y0) / c1[j + 1];
        const double y2 = (b[j + 2] - c0[j + 2] * y0 - c1[j + 2] * y1) / c2[j + 2];
        const double y3 = (b[j + 3] - c0[j + 3] * y0 - c1[j + 3] * y1 - c2[j + 3] * y2) / c3[j + 3];
        b[j] = y0;
        b[j + 1] = y1;
        b[j + 2] = y2;
        b[j + 3] = y3;
        for (i = j + 4; i < n; ++i) b[i] -= (c0[i] * y0 + c1[i] * y1) + (c2[i] * y2 + c3[i] * y3);
    }
    for (; j < n; ++j) {
        const double *cj = a + (size_t)j * lda;
        const double y = b[j] / cj[j];
        b[j] = y;
        for (i = j + 1; i < n; ++i) b[i] -= cj[i] * y;
    }
    for (j = n - 1; j >= 0; --j) {
        const double *cj = a + (size_t)j * lda;
        double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
        for (i = j + 1; i + 4 <= n; i += 4) {
            s0 += cj[i] * b[i];
            s1 += cj[i + 1] * b[i + 1];
            s2 += cj[i + 2] * b[i + 2];
            s3 += cj[i + 3] * b[i + 3];
        }
        for (; i < n; ++i) s0 += cj[i] * b[i];
        b[j] = (b[j] - ((s0 + s1) + (s2 + s3))) / cj[j];
    }
}

subsfm_status sf_cholesky(int n, double *a, int lda)
{
    if (n < 0) return SUBSFM_ERR_INTERNAL;
    if (n == 0) return SUBSFM_OK;
    if (a == NULL || lda < max_int(1, n)) return SUBSFM_ERR_INTERNAL;
    SF_FAULT_POINT(SUBSFM_ERR_RANK_DEFICIENT);
    return cholesky_left_looking(n, a, lda);
}

subsfm_status sf_cholesky_solve(int n, int nrhs, const double *a, int lda, double *b, int ldb)
{
    int r;
    if (n < 0 || nrhs < 0) return SUBSFM_ERR_INTERNAL;
    if (n == 0 || nrhs == 0) return SUBSFM_OK;
    if (a == NULL || b == NULL || lda < max_int(1, n) || ldb < max_int(1, n)) return SUBSFM_ERR_INTERNAL;
    for (r = 0; r < nrhs; ++r) cholesky_solve_one(n, a, lda, b + (size_t)r * ldb);
    return SUBSFM_OK;
}

subsfm_status sf_lu_solve(int n, int nrhs, double *a, int lda, int *ipiv, double *b, int ldb)
{
    lapack_int info;
    if (n < 0 || nrhs < 0) return SUBSFM_ERR_INTERNAL;
    if (n == 0 || nrhs == 0) return SUBSFM_OK;
    if (a == NULL || b == NULL || ipiv == NULL || lda < max_int(1, n) || ldb < max_int(1, n))
        return SUBSFM_ERR_INTERNAL;
    SF_FAULT_POINT(SUBSFM_ERR_RANK_DEFICIENT);
    /* lapack_int has the width of int (asserted above) but may be another type
     * (int32_t is long on newlib targets), hence the cast. */
    info = LAPACKE_dgesv_work(LAPACK_COL_MAJOR, n, nrhs, a, lda, (lapack_int *)ipiv, b, ldb);
    if (info > 0) return SUBSFM_ERR_RANK_DEFICIENT;
    return status_from_info(info);
}

void sf_gemm(char transa, char transb, int m, int n, int k, double alpha, const double *a, int lda,
             const double *b, int ldb, double beta, double *c, int ldc)
{
    sf_kernel_gemm(transa == 'T', transb == 'T', m, n, k, alpha, a, lda, b, ldb, beta, c, ldc);
}

void sf_syrk_lower(char trans, int n, int k, double alpha, const double *a, int lda, double beta,
                   double *c, int ldc)
{
    sf_kernel_syrk_lower(trans == 'T', n, k, alpha, a, lda, beta, c, ldc);
}

subsfm_status sf_sym_eig_top_lwork(int n, size_t *lwork, size_t *liwork)
{
    subsfm_status st;
    if (n < 0) return SUBSFM_ERR_INTERNAL;
    if (n == 0) { *lwork = *liwork = 1; return SUBSFM_OK; }
    /* dsyevr: optimal lwork (NB + 6) n with NB the larger of dsytrd's and
     * dormtr's block sizes (minimum 26 n), liwork 10 n */
    if ((st = lwork_fits((SF_LAPACK_NB + 6.0) * n, lwork)) != SUBSFM_OK) return st;
    return lwork_fits(10.0 * n, liwork);
}

/* All eigenpairs by the own tridiagonal QL (dsyevr's bits depend on the
 * OpenBLAS thread count: its dsytrd), the `count` largest copied out;
 * isuppz and iwork are not needed then. */
subsfm_status sf_sym_eig_top(int n, int count, double *a, int lda, double *w, double *z, int ldz,
                             int *isuppz, double *work, size_t lwork, int *iwork, size_t liwork)
{
    int j, i;
    if (n < 1 || count < 1 || count > n || a == NULL || w == NULL || z == NULL || isuppz == NULL ||
        work == NULL || iwork == NULL || lda < n || ldz < n || !lwork_ok(lwork, max_int(1, 26 * n)) ||
        liwork < (size_t)(10 * n) || liwork > (size_t)INT_MAX)
        return SUBSFM_ERR_INTERNAL;
    SF_FAULT_POINT(SUBSFM_ERR_LAPACK);
    if (!sf_kernel_sym_eig(1, n, a, lda, work + n, work)) return SUBSFM_ERR_LAPACK;
    for (j = 0; j < count; ++j) {
        const double *v = a + (size_t)(n - count + j) * lda;
        w[j] = work[n + n - count + j];
        for (i = 0; i < n; ++i) z[i + (size_t)j * ldz] = v[i];
    }
    return SUBSFM_OK;
}
