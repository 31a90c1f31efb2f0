/* kernel_svd.c - Householder QR, its application, and the thin SVD by
 * one-sided Jacobi on the transposed triangular factor (kernels.h), in a
 * fixed order of operations. The SVD: A = Q R (or A^T = Q R when A is wide);
 * the columns of G = R^T are rotated in pairs, G <- G J, until each pair is
 * orthogonal (Hestenes, J. SIAM 6 (1958); Demmel and Veselic, SIAM J. Matrix
 * Anal. Appl. 13 (1992) on its accuracy; Drmac and Veselic, SIAM J. Matrix
 * Anal. Appl. 29 (2008) on Jacobi after QR, on R^T); then G = U' diag(s) and
 * R = V diag(s) U'^T with V the product of the rotations, so A = (Q V)
 * diag(s) U'^T (tall) or A = U' diag(s) (Q V)^T (wide). The vectors that come
 * out as G's normalised columns (V of a tall A, U of a wide one) need no
 * accumulated rotations. */
#include "kernels.h"
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

#define SVD_SWEEPS 60

/* ||x|| of x[n] without overflow or underflow in the squares. */
static double scaled_norm(int n, const double *x)
{
    double scale = 0.0, ss = 0.0;
    int i;
    for (i = 0; i < n; ++i)
        if (fabs(x[i]) > scale) scale = fabs(x[i]);
    if (!(scale > 0.0)) return 0.0;
    for (i = 0; i < n; ++i) ss += (x[i] / scale) * (x[i] / scale);
    return scale * sqrt(ss);
}

/* H_r = I - tau v v^T (v_r = 1, v below row r of column r of a) applied to
 * C from the left (rows r.. of each column; four columns share each pass
 * over v) or from the right (columns r.. of each row). */
static void reflect_left4(int m, int r, const double *v, double tau, double *c0, double *c1, double *c2,
                          double *c3)
{
    double w0 = c0[r], w1 = c1[r], w2 = c2[r], w3 = c3[r];
    int i;
    for (i = r + 1; i < m; ++i) {
        const double vi = v[i];
        w0 += vi * c0[i];
        w1 += vi * c1[i];
        w2 += vi * c2[i];
        w3 += vi * c3[i];
    }
    w0 *= tau; w1 *= tau; w2 *= tau; w3 *= tau;
    c0[r] -= w0; c1[r] -= w1; c2[r] -= w2; c3[r] -= w3;
    for (i = r + 1; i < m; ++i) {
        const double vi = v[i];
        c0[i] -= w0 * vi;
        c1[i] -= w1 * vi;
        c2[i] -= w2 * vi;
        c3[i] -= w3 * vi;
    }
}

static void reflect(int left, int m, int n, int r, const double *a, int lda, double tau, double *c, int ldc)
{
    const double *v = a + (size_t)r * lda;
    int i, j = 0;
    if (tau == 0.0) return;
    if (left) {
        for (; j + 4 <= n; j += 4) {
            double *cj = c + (size_t)j * ldc;
            reflect_left4(m, r, v, tau, cj, cj + ldc, cj + 2 * (size_t)ldc, cj + 3 * (size_t)ldc);
        }
        for (; j < n; ++j) {
            double *cj = c + (size_t)j * ldc, w = cj[r];
            for (i = r + 1; i < m; ++i) w += v[i] * cj[i];
            w *= tau;
            cj[r] -= w;
            for (i = r + 1; i < m; ++i) cj[i] -= w * v[i];
        }
    } else {
        for (i = 0; i < m; ++i) {
            double w = c[i + (size_t)r * ldc];
            for (j = r + 1; j < n; ++j) w += c[i + (size_t)j * ldc] * v[j];
            w *= tau;
            c[i + (size_t)r * ldc] -= w;
            for (j = r + 1; j < n; ++j) c[i + (size_t)j * ldc] -= w * v[j];
        }
    }
}

void sf_kernel_qr(int m, int n, double *a, int lda, double *tau)
{
    int i, j;
    for (j = 0; j < n; ++j) {
        double *aj = a + (size_t)j * lda, alpha = aj[j], xnorm = scaled_norm(m - j - 1, aj + j + 1), beta, d;
        if (xnorm == 0.0) { /* H = I (dlarfg's tau = 0) */
            tau[j] = 0.0;
            continue;
        }
        beta = -copysign(hypot(alpha, xnorm), alpha);
        tau[j] = (beta - alpha) / beta;
        d = alpha - beta; /* |d| >= xnorm >= |x_i|: the quotients cannot overflow, a reciprocal could */
        for (i = j + 1; i < m; ++i) aj[i] /= d;
        aj[j] = beta;
        reflect(1, m, n - j - 1, j, a, lda, tau[j], aj + lda, lda); /* H_j on the later columns */
    }
}

void sf_kernel_qr_apply(int left, int trans, int m, int n, int k, const double *a, int lda,
                        const double *tau, double *c, int ldc)
{
    /* Q = H_0 ... H_{k-1}: Q C and C Q^T take the reflectors last to first */
    const int backwards = left != trans;
    int r;
    for (r = 0; r < k; ++r) {
        const int h = backwards ? k - 1 - r : r;
        reflect(left, m, n, h, a, lda, tau[h], c, ldc);
    }
}

size_t sf_kernel_svd_lwork(int m, int n)
{
    const size_t p = (size_t)(m < n ? m : n), q = (size_t)(m < n ? n : m);
    const double need = (m < n ? (double)p * (double)q : 0.0) + 2.0 * (double)p + 2.0 * (double)p * (double)p;
    if (need >= (double)SIZE_MAX) return SIZE_MAX; /* a 32-bit size_t */
    return (m < n ? p * q : 0) + 2 * p + 2 * p * p;
}

static double dot(int n, const double *x, const double *y)
{
    double s0 = 0.0, s1 = 0.0;
    int i;
    for (i = 0; i + 2 <= n; i += 2) {
        s0 += x[i] * y[i];
        s1 += x[i + 1] * y[i + 1];
    }
    if (i < n) s0 += x[i] * y[i];
    return s0 + s1;
}

/* Columns p, q of the n-row x (and of v when given) rotated by (c, s). */
static void rotate_columns(int n, double *x, double *v, int p, int q, double c, double s)
{
    double *xp = x + (size_t)p * n, *xq = x + (size_t)q * n;
    int i;
    for (i = 0; i < n; ++i) {
        const double a = xp[i], b = xq[i];
        xp[i] = c * a - s * b;
        xq[i] = s * a + c * b;
    }
    if (v != NULL) rotate_columns(n, v, NULL, p, q, c, s);
}

/* One-sided Jacobi on the n x n g (ld n), the rotations accumulated in v
 * (ld n, the identity on entry) when given: until every pair of columns has
 * |g_p . g_q| <= sqrt(n) eps |g_p| |g_q|. The rotation zeroes g_p . g_q:
 * t = tan(theta) the smaller root of t^2 + 2 zeta t - 1 = 0,
 * zeta = (|g_q|^2 - |g_p|^2) / (2 g_p . g_q); the squared norms nrm[n] then
 * change by -t g_p . g_q and +t g_p . g_q (Rutishauser), so one dot product
 * per pair is formed; they are recomputed at the start of every sweep. A
 * column whose norm falls to n eps |A|_F is set to zero there (a rounding-
 * level column has no direction to converge to; the change is within the
 * backward error of the QR). Returns 0 if 60 sweeps do not settle. */
static int one_sided_jacobi(int n, double *g, double *v, double *nrm)
{
    const double tol = sqrt((double)n) * DBL_EPSILON;
    double total = 0.0, negligible;
    int sweep, p, q, i;
    for (p = 0; p < n; ++p) total += dot(n, g + (size_t)p * n, g + (size_t)p * n);
    negligible = (n * DBL_EPSILON) * (n * DBL_EPSILON) * total;
    for (sweep = 0; sweep < SVD_SWEEPS; ++sweep) {
        int rotated = 0;
        for (p = 0; p < n; ++p) {
            nrm[p] = dot(n, g + (size_t)p * n, g + (size_t)p * n);
            if (nrm[p] <= negligible) { /* rounding noise of |A|: its singular value is 0 */
                for (i = 0; i < n; ++i) g[i + (size_t)p * n] = 0.0;
                nrm[p] = 0.0;
            }
        }
        for (p = 0; p < n - 1; ++p)
            for (q = p + 1; q < n; ++q) {
                const double alpha = nrm[p], beta = nrm[q];
                const double gamma = dot(n, g + (size_t)p * n, g + (size_t)q * n);
                double zeta, t, c;
                if (fabs(gamma) <= tol * sqrt(alpha) * sqrt(beta)) continue;
                rotated = 1;
                zeta = (beta - alpha) / (2.0 * gamma);
                t = fabs(zeta) < 1e150 ? 1.0 / (fabs(zeta) + sqrt(1.0 + zeta * zeta)) : 0.5 / fabs(zeta);
                t = copysign(t, zeta);
                c = 1.0 / sqrt(1.0 + t * t);
                rotate_columns(n, g, v, p, q, c, c * t);
                nrm[p] = alpha - t * gamma;
                nrm[q] = beta + t * gamma;
                if (!(nrm[p] > 0.0)) nrm[p] = dot(n, g + (size_t)p * n, g + (size_t)p * n);
                if (!(nrm[q] > 0.0)) nrm[q] = dot(n, g + (size_t)q * n, g + (size_t)q * n);
            }
        if (!rotated) return 1;
    }
    return 0;
}

static void swap_columns(int n, double *x, int p, int q)
{
    double *xp = x + (size_t)p * n, *xq = x + (size_t)q * n;
    int i;
    for (i = 0; i < n; ++i) {
        const double t = xp[i];
        xp[i] = xq[i];
        xq[i] = t;
    }
}

/* s_j = |g_j| in descending order (g's and v's columns with them), then
 * g's columns normalised; a zero column becomes the first unit vector
 * orthogonal to the columns before it (Gram-Schmidt, twice), so that g is
 * orthogonal. */
static void singular_values_and_vectors(int n, double *g, double *v, double *s)
{
    int i, j, k, e;
    for (j = 0; j < n; ++j) s[j] = scaled_norm(n, g + (size_t)j * n);
    for (j = 0; j < n - 1; ++j) {
        k = j;
        for (i = j + 1; i < n; ++i)
            if (s[i] > s[k]) k = i;
        if (k != j) {
            const double t = s[j];
            s[j] = s[k];
            s[k] = t;
            swap_columns(n, g, j, k);
            if (v != NULL) swap_columns(n, v, j, k);
        }
    }
    for (j = 0; j < n; ++j) {
        double *gj = g + (size_t)j * n;
        if (s[j] > 0.0) {
            for (i = 0; i < n; ++i) gj[i] /= s[j];
            continue;
        }
        for (e = 0; e < n; ++e) {
            double norm;
            int pass;
            for (i = 0; i < n; ++i) gj[i] = i == e ? 1.0 : 0.0;
            for (pass = 0; pass < 2; ++pass)
                for (k = 0; k < j; ++k) {
                    const double *gk = g + (size_t)k * n, d = dot(n, gk, gj);
                    for (i = 0; i < n; ++i) gj[i] -= d * gk[i];
                }
            norm = scaled_norm(n, gj);
            if (norm > 0.5) {
                for (i = 0; i < n; ++i) gj[i] /= norm;
                break;
            }
        }
    }
}

/* The largest |a_ij|, or -1 when some entry is not finite. */
static double max_abs(int m, int n, const double *a, int lda)
{
    double big = 0.0;
    int i, j;
    for (j = 0; j < n; ++j)
        for (i = 0; i < m; ++i) {
            const double x = a[i + (size_t)j * lda];
            if (!isfinite(x)) return -1.0;
            if (fabs(x) > big) big = fabs(x);
        }
    return big;
}

int sf_kernel_svd(int want_u, int want_vt, int m, int n, double *a, int lda, double *s, double *u,
                  int ldu, double *vt, int ldvt, double *work)
{
    const int wide = m < n, p = wide ? m : n, q = wide ? n : m;
    double *f = wide ? work : a, *tau = wide ? work + (size_t)p * q : work, *g = tau + p, *v = g + (size_t)p * p;
    const int ldf = wide ? q : lda, need_v = wide ? want_vt : want_u; /* the rotations are kept */
    double big = max_abs(m, n, a, lda);
    int i, j, e = 0;
    if (big < 0.0) return 0;
    if (big > 0.0 && (big > 0x1p500 || big < 0x1p-500)) { /* exact power-of-two scaling */
        (void)frexp(big, &e);
        e = 1 - e;
    }
    if (wide) /* f = A^T, q x p */
        for (j = 0; j < n; ++j)
            for (i = 0; i < m; ++i) f[j + (size_t)i * q] = a[i + (size_t)j * lda];
    if (e != 0)
        for (j = 0; j < p; ++j)
            for (i = 0; i < q; ++i) f[i + (size_t)j * ldf] = ldexp(f[i + (size_t)j * ldf], e);
    sf_kernel_qr(q, p, f, ldf, tau);
    for (j = 0; j < p; ++j) /* g = R^T, lower triangular */
        for (i = 0; i < p; ++i) g[i + (size_t)j * p] = i >= j ? f[j + (size_t)i * ldf] : 0.0;
    for (j = 0; j < p * p; ++j) v[j] = 0.0;
    for (j = 0; j < p; ++j) v[j + (size_t)j * p] = 1.0;
    if (!one_sided_jacobi(p, g, need_v ? v : NULL, v + (size_t)p * p)) return 0;
    singular_values_and_vectors(p, g, need_v ? v : NULL, s);
    if (e != 0)
        for (j = 0; j < p; ++j) s[j] = ldexp(s[j], -e);
    /* R^T = G V^T with G = U' diag(s): R = V diag(s) U'^T */
    if (want_vt && !wide) /* V of A = U' */
        for (j = 0; j < p; ++j)
            for (i = 0; i < p; ++i) vt[j + (size_t)i * ldvt] = g[i + (size_t)j * p];
    if (want_u && wide) /* A = R^T Q^T = U' diag(s) (Q V)^T: U of A = U' */
        for (j = 0; j < p; ++j) memcpy(u + (size_t)j * ldu, g + (size_t)j * p, sizeof(double) * (size_t)p);
    if (want_u && !wide) { /* U of A = Q [V; 0] */
        for (j = 0; j < p; ++j)
            for (i = 0; i < q; ++i) u[i + (size_t)j * ldu] = i < p ? v[i + (size_t)j * p] : 0.0;
        sf_kernel_qr_apply(1, 0, q, p, p, f, ldf, tau, u, ldu);
    }
    if (want_vt && wide) { /* V^T of A = [V^T 0] Q^T */
        for (j = 0; j < q; ++j)
            for (i = 0; i < p; ++i) vt[i + (size_t)j * ldvt] = j < p ? v[j + (size_t)i * p] : 0.0;
        sf_kernel_qr_apply(0, 1, p, q, p, f, ldf, tau, vt, ldvt);
    }
    return 1;
}
