/* proj_steps.c - the numerical steps of paper 001 shared by the batch solver,
 * the dual form and the stream: image bases, the depth gauge, cameras and
 * sigma-hat (41), the duplicate-track check (the depth update is proj_depth.c). */
#include "projective/proj.h"
#include "core/linalg.h"
#include <math.h>

/* q -= (q . p) p, twice (classical Gram-Schmidt with re-orthogonalisation
 * keeps the basis orthonormal to rounding even for pixel-sized columns). */
static void remove_component(double *q, const double *p, int n)
{
    int pass, j;
    for (pass = 0; pass < 2; ++pass) {
        double c = sf_dot(q, p, n);
        for (j = 0; j < n; ++j) q[j] -= c * p[j];
    }
}

/* The basis by Gram-Schmidt, with the rank test (the reference path). */
static subsfm_status basis_gram_schmidt(double *Q, const double *u, const double *w, int n)
{
    int k, j;
    for (j = 0; j < n; ++j) {
        double wj = w ? w[j] : 1.0;
        Q[j] = wj;
        Q[n + j] = wj * u[2 * j];
        Q[2 * n + j] = wj * u[2 * j + 1];
    }
    for (k = 0; k < 3; ++k) {
        double *q = Q + (size_t)k * n;
        double before = sqrt(sf_dot(q, q, n)), after;
        int p;
        for (p = 0; p < k; ++p) remove_component(q, Q + (size_t)p * n, n);
        after = sqrt(sf_dot(q, q, n));
        /* rank < 3: the column is (numerically) in the span of the others */
        if (!(after > 1e-12 * before) || !(after > 0.0)) return SUBSFM_ERR_DEGENERATE;
        for (j = 0; j < n; ++j) q[j] /= after;
    }
    return SUBSFM_OK;
}

/* Q <- Q R^-1 for the Cholesky factor R of Q^T Q (3 columns): one
 * Cholesky-QR pass. 0 when a pivot falls below 1e-6 of its column's norm
 * (the Gram matrix squares the conditioning, and its rounding, about 1e-16
 * of the squared norm, must stay far below the pivot; the caller then takes
 * Gram-Schmidt with its own rank test). */
static int cholesky_qr_pass(double *Q, int n)
{
    double g[9] = { 0.0 }, diag[3], r00, r10, r20, r11, r21, r22;
    double *q0 = Q, *q1 = Q + n, *q2 = Q + 2 * (size_t)n;
    int j, k;
    /* lower triangle of the column-major 3 x 3 Gram matrix */
    for (j = 0; j < n; ++j) {
        g[0] += q0[j] * q0[j]; g[1] += q1[j] * q0[j]; g[2] += q2[j] * q0[j];
        g[4] += q1[j] * q1[j]; g[5] += q2[j] * q1[j]; g[8] += q2[j] * q2[j];
    }
    diag[0] = g[0], diag[1] = g[4], diag[2] = g[8];
    if (!isfinite(g[0] + g[4] + g[8]) || sf_cholesky(3, g, 3) != SUBSFM_OK) return 0;
    for (k = 0; k < 3; ++k)
        if (!(g[4 * k] * g[4 * k] > 1e-12 * diag[k])) return 0;
    r00 = g[0], r10 = g[1], r20 = g[2], r11 = g[4], r21 = g[5], r22 = g[8];
    for (j = 0; j < n; ++j) {
        double a = q0[j] / r00, b = (q1[j] - r10 * a) / r11;
        q2[j] = (q2[j] - r20 * a - r21 * b) / r22;
        q0[j] = a;
        q1[j] = b;
    }
    return 1;
}

subsfm_status sf_proj_image_basis(double *Q, const double *u, const double *w, int n)
{
    double sw = 0.0, su = 0.0, sv = 0.0, ubar, vbar;
    int j;
    /* span(w, w u, w v) = span(w, w (u - ubar), w (v - vbar)): centring at
     * the weighted mean makes the columns nearly orthogonal, so that two
     * Cholesky-QR passes give the Gram-Schmidt basis to rounding (the same
     * Q in exact arithmetic: the centring is a unit upper-triangular change
     * of the columns) in five passes over the data instead of about 14 */
    for (j = 0; j < n; ++j) {
        double w2 = w ? w[j] * w[j] : 1.0;
        sw += w2;
        su += w2 * u[2 * j];
        sv += w2 * u[2 * j + 1];
    }
    if (!(sw > 0.0) || !isfinite(su + sv)) return basis_gram_schmidt(Q, u, w, n);
    ubar = su / sw;
    vbar = sv / sw;
    for (j = 0; j < n; ++j) {
        double wj = w ? w[j] : 1.0;
        Q[j] = wj;
        Q[n + j] = wj * (u[2 * j] - ubar);
        Q[2 * n + j] = wj * (u[2 * j + 1] - vbar);
    }
    if (cholesky_qr_pass(Q, n) && cholesky_qr_pass(Q, n)) return SUBSFM_OK;
    return basis_gram_schmidt(Q, u, w, n);
}

subsfm_status sf_proj_fix_gauge(double *lam, int m, int n, int depths)
{
    int i, j;
    if (depths == SUBSFM_PROJ_DEPTHS_RELATIVE) return SUBSFM_OK;
    if (depths == SUBSFM_PROJ_DEPTHS_BALANCED) {
        /* Every image at unit norm first (a free scale per image): a stream
         * updates only its window, and a frozen frame kept at its balanced
         * scale would otherwise dominate every point's rms, leaving the
         * other images' depths badly scaled for the least-squares cameras. */
        for (i = 0; i < m; ++i) {
            double *li = lam + (size_t)i * n, norm = 0.0;
            for (j = 0; j < n; ++j) norm += li[j] * li[j];
            norm = sqrt(norm);
            if (!(norm > 0.0) || !isfinite(norm)) return SUBSFM_ERR_NO_CONVERGENCE;
            for (j = 0; j < n; ++j) li[j] /= norm;
        }
    }
    for (j = 0; j < n; ++j) {
        double scale = 0.0;
        if (depths == SUBSFM_PROJ_DEPTHS_KINETIC) {
            scale = lam[j]; /* (36): q_ij = lambda_ij / lambda_1j */
        } else {
            for (i = 0; i < m; ++i) scale += lam[(size_t)i * n + j] * lam[(size_t)i * n + j];
            scale = sqrt(scale / m);
        }
        if (!(fabs(scale) > 1e-300) || !isfinite(scale)) return SUBSFM_ERR_NO_CONVERGENCE;
        for (i = 0; i < m; ++i) lam[(size_t)i * n + j] /= scale;
    }
    return SUBSFM_OK;
}

double sf_proj_relative_change(const double *a, const double *b, size_t count)
{
    double mx = 0.0, ss = 0.0;
    size_t k;
    for (k = 0; k < count; ++k) {
        double d = fabs(a[k] - b[k]);
        if (!(d <= mx)) mx = d;
        ss += b[k] * b[k];
    }
    if (!(ss > 0.0)) return INFINITY;
    return mx / sqrt(ss / (double)count);
}

subsfm_status sf_proj_cameras(double *P, double *sse, const double *u, const double *lam,
                              const double *E, int m, int n)
{
    int i, j, r, c;
    double total = 0.0;
    for (i = 0; i < m; ++i) {
        const double *ui = u + (size_t)i * n * 2;
        const double *li = lam + (size_t)i * n;
        double *Pi = P + (size_t)i * 12;
        for (r = 0; r < 12; ++r) Pi[r] = 0.0;
        /* P_i = U_i Lambda_i X^+ with X^+ = E (section 5.1) */
        for (j = 0; j < n; ++j) {
            double row[3];
            row[0] = ui[2 * j] * li[j];
            row[1] = ui[2 * j + 1] * li[j];
            row[2] = li[j];
            for (r = 0; r < 3; ++r)
                for (c = 0; c < 4; ++c) Pi[r * 4 + c] += row[r] * E[(size_t)c * n + j];
        }
        for (j = 0; j < n; ++j) {
            double x[3];
            for (r = 0; r < 3; ++r) {
                x[r] = 0.0;
                for (c = 0; c < 4; ++c) x[r] += Pi[r * 4 + c] * E[(size_t)c * n + j];
            }
            if (!(fabs(x[2]) > 0.0)) return SUBSFM_ERR_NO_CONVERGENCE;
            {
                double du = x[0] / x[2] - ui[2 * j], dv = x[1] / x[2] - ui[2 * j + 1];
                total += du * du + dv * dv;
            }
        }
    }
    if (!isfinite(total)) return SUBSFM_ERR_NO_CONVERGENCE;
    *sse = total;
    return SUBSFM_OK;
}

double sf_proj_sigma_hat(double sse, int m, int n)
{
    /* (41): d = 2mn - 3n - 11m + 15 degrees of freedom of the residual */
    double d = 2.0 * m * n - 3.0 * n - 11.0 * m + 15.0;
    if (!(d > 0.0)) return 0.0;
    return sqrt(sse / d);
}

/* Lexicographic order of tracks j and l over every image coordinate. */
typedef struct tracks { const double *u; int m, n; } tracks;

static int track_compare(const double *u, int m, int n, int j, int l)
{
    int i, k;
    for (i = 0; i < m; ++i)
        for (k = 0; k < 2; ++k) {
            double a = u[((size_t)i * n + j) * 2 + k], b = u[((size_t)i * n + l) * 2 + k];
            if (a < b) return -1;
            if (a > b) return 1;
        }
    return 0;
}

static int track_less(const void *ctx, int j, int l)
{
    const tracks *t = (const tracks *)ctx;
    return track_compare(t->u, t->m, t->n, j, l) < 0;
}

int sf_proj_has_duplicates(const double *u, int m, int n, int *idx)
{
    tracks t;
    int j;
    /* sort, then compare neighbours: O(n log n) */
    t.u = u;
    t.m = m;
    t.n = n;
    sf_sort_indices(idx, n, track_less, &t);
    for (j = 0; j + 1 < n; ++j)
        if (track_compare(u, m, n, idx[j], idx[j + 1]) == 0) return 1;
    return 0;
}
