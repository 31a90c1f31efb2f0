/* proj_depth.c - the depth update (37)-(38) of paper 001: the depths of one
 * image are the smallest eigenvector of M = diag(h) - F F^T (n x n, never
 * formed), F = [diag(b_1) E, diag(b_2) E, diag(b_3) E] (n x 12) for the
 * orthonormal image basis B = [b_1 b_2 b_3] and reconstruction basis E.
 *
 * Two solvers of the same eigenproblem:
 *  - cold (no previous answer): the secular equation of diag(h) - F F^T,
 *    lambda_min(I - K(mu)) = 0 with K(mu) = F^T (diag(h) - mu)^-1 F
 *    (12 x 12), by the safeguarded Newton iteration of core/dlr.c (shared
 *    with the small-baseline depth steps); about ten 12 x 12 eigenproblems;
 *  - warm (the previous iteration's depths and eigenvalue of this image):
 *    inverse iteration with a shift s just below the smallest eigenvalue,
 *    (M - s)^-1 applied through Woodbury's identity with the one 12 x 12
 *    factor of I - K(s). The factor exists exactly when s lies below every
 *    eigenvalue of M (Sylvester's inertia of the 2 x 2 block matrix
 *    [[diag(h) - s, F], [F^T, I]]), so a successful factorisation certifies
 *    that the iteration converges to the smallest eigenvector; a failed one
 *    lowers the shift, and a stall falls back to the cold solver. */
#include "projective/proj.h"
#include "core/linalg.h"
#include <math.h>
#include <string.h>

void sf_proj_depth_layout(sf_arena *a, sf_proj_depth_scratch *s, int n)
{
    s->G = sf_arena_doubles(a, (size_t)n * 12);
    s->h = sf_arena_doubles(a, (size_t)n);
    s->v = sf_arena_doubles(a, (size_t)n * 3);
    /* c = 12 columns: the size query of its eigensolver cannot overflow */
    (void)sf_dlr_scratch_layout(a, &s->dlr, 12);
    s->K = s->dlr.M;
}

/* h_j = |row j of B|^2, the diagonal of (38); returns min h. F is never
 * formed: its columns are products of B's and E's. */
static double depth_diagonal(const double *B, int n, const sf_proj_depth_scratch *s)
{
    int j;
    double hmin = INFINITY;
    for (j = 0; j < n; ++j) {
        double h = B[j] * B[j] + B[(size_t)n + j] * B[(size_t)n + j] +
                   B[(size_t)2 * n + j] * B[(size_t)2 * n + j];
        s->h[j] = h;
        if (!(h >= hmin)) hmin = h;
    }
    return hmin;
}

/* K = F^T diag(d) F with d_j = 1 / (h_j - mu), both triangles, through
 * G = diag(d)^(1/2) F, column 4k + c of G = b_k .* e_c .* d^(1/2) (one square
 * root per row); v column 0 is scratch. */
/* g_c = w .* e_c for one column pair, two rows per step (vector registers;
 * every pointer its own restrict parameter, which the vectoriser needs). */
static void scaled_column(double *restrict g, const double *restrict w, const double *restrict e, int n)
{
    int j, q;
    for (j = 0; j + 1 < n; j += 2)
        for (q = 0; q < 2; ++q) g[j + q] = w[j + q] * e[j + q];
    if (j < n) g[j] = w[j] * e[j];
}

/* g .*= e, in place (the same products as scaled_column's). */
static void scale_column(double *restrict g, const double *restrict e, int n)
{
    int j, q;
    for (j = 0; j + 1 < n; j += 2)
        for (q = 0; q < 2; ++q) g[j + q] *= e[j + q];
    if (j < n) g[j] *= e[j];
}

/* g_c = b .* r .* e_c for the four columns e_c of E (the product w = b .* r
 * first, as one factor, kept in g_3 until the last product), g = G's
 * columns 4k .. 4k + 3. */
static void scaled_row_products(double *g, const double *b, const double *r, const double *E, int n)
{
    double *g3 = g + 3 * (size_t)n;
    int c;
    scaled_column(g3, b, r, n);
    for (c = 0; c < 3; ++c) scaled_column(g + (size_t)c * n, g3, E + (size_t)c * n, n);
    scale_column(g3, E + 3 * (size_t)n, n);
}

static void shifted_gram(double mu, const double *B, const double *E, int n, const sf_proj_depth_scratch *s)
{
    int j, k;
    double *root = s->v;
    for (j = 0; j < n; ++j) root[j] = 1.0 / sqrt(s->h[j] - mu);
    for (k = 0; k < 3; ++k) scaled_row_products(s->G + (size_t)(4 * k) * n, B + (size_t)k * n, root, E, n);
    sf_proj_column_gram(s->K, s->G, n, 12);
}

/* The twelve products b_jk e_jc v_j of row j added to the sums a[.][q]. */
#define F_ROW_PRODUCTS(a, q, j)                                                                  \
    do {                                                                                         \
        const double x0 = b0[j] * v[j], x1 = b1[j] * v[j], x2 = b2[j] * v[j];                    \
        const double f0 = e0[j], f1 = e1[j], f2 = e2[j], f3 = e3[j];                             \
        a[0][q] += x0 * f0; a[1][q] += x0 * f1; a[2][q] += x0 * f2; a[3][q] += x0 * f3;          \
        a[4][q] += x1 * f0; a[5][q] += x1 * f1; a[6][q] += x1 * f2; a[7][q] += x1 * f3;          \
        a[8][q] += x2 * f0; a[9][q] += x2 * f1; a[10][q] += x2 * f2; a[11][q] += x2 * f3;        \
    } while (0)

/* t = F^T v (12): t[4k + c] = sum_j B_jk E_jc v_j, one pass over B and E,
 * each sum in two lanes (even and odd rows; an odd last row joins the even
 * lane) so that the compiler keeps the pairs in vector registers. */
static void f_transpose_times(double t[12], const double *v, const double *B, const double *E, int n)
{
    const double *b0 = B, *b1 = B + n, *b2 = B + 2 * (size_t)n;
    const double *e0 = E, *e1 = E + n, *e2 = E + 2 * (size_t)n, *e3 = E + 3 * (size_t)n;
    double a[12][2] = { { 0.0 } };
    int j, c, q;
    for (j = 0; j + 1 < n; j += 2)
        for (q = 0; q < 2; ++q) F_ROW_PRODUCTS(a, q, j + q);
    if (j < n) F_ROW_PRODUCTS(a, 0, j);
    for (c = 0; c < 12; ++c) t[c] = a[c][0] + a[c][1];
}
#undef F_ROW_PRODUCTS

/* y_j += d_j (F z)_j, (F z)_j = sum_k B_jk sum_c E_jc z[4k + c]. */
#define ADD_SCALED_F_ROW(j)                                                                      \
    do {                                                                                         \
        const double f0 = e0[j], f1 = e1[j], f2 = e2[j], f3 = e3[j];                             \
        y[j] += d[j] * (b0[j] * (z[0] * f0 + z[1] * f1 + z[2] * f2 + z[3] * f3) +                \
                        b1[j] * (z[4] * f0 + z[5] * f1 + z[6] * f2 + z[7] * f3) +                \
                        b2[j] * (z[8] * f0 + z[9] * f1 + z[10] * f2 + z[11] * f3));              \
    } while (0)

/* y += d .* (F z), two rows per step (for vector registers). */
static void add_scaled_f_times(double *restrict y, const double *restrict d, const double z[12],
                               const double *restrict B, const double *restrict E, int n)
{
    const double *restrict b0 = B, *restrict b1 = B + n, *restrict b2 = B + 2 * (size_t)n;
    const double *restrict e0 = E, *restrict e1 = E + n, *restrict e2 = E + 2 * (size_t)n,
                 *restrict e3 = E + 3 * (size_t)n;
    int j, q;
    for (j = 0; j + 1 < n; j += 2)
        for (q = 0; q < 2; ++q) ADD_SCALED_F_ROW(j + q);
    if (j < n) ADD_SCALED_F_ROW(j);
}
#undef ADD_SCALED_F_ROW

/* lam = v / |v| with a positive sum; SUBSFM_ERR_NO_CONVERGENCE for v = 0. */
static subsfm_status unit_positive(double *lam, const double *v, int n)
{
    int j;
    double norm = 0.0, sum = 0.0;
    for (j = 0; j < n; ++j) { norm += v[j] * v[j]; sum += v[j]; }
    norm = sqrt(norm);
    if (!(norm > 0.0) || !isfinite(norm)) return SUBSFM_ERR_NO_CONVERGENCE;
    if (sum < 0.0) norm = -norm;
    norm = 1.0 / norm;
    for (j = 0; j < n; ++j) lam[j] = v[j] * norm;
    return SUBSFM_OK;
}

/* F = [diag(b_k) E] (n x 12) into G, column 4k + c = b_k .* e_c. */
static void depth_system(const double *B, const double *E, int n, const sf_proj_depth_scratch *s)
{
    int j, k, c;
    for (k = 0; k < 3; ++k)
        for (c = 0; c < 4; ++c) {
            const double *bk = B + (size_t)k * n, *ec = E + (size_t)c * n;
            double *g = s->G + (size_t)(4 * k + c) * n;
            for (j = 0; j < n; ++j) g[j] = bk[j] * ec[j];
        }
}

/* The cold solver: the smallest eigenpair of diag(h) - F F^T by its secular
 * equation (core/dlr.c). The matrix is positive semi-definite (lower bound
 * 0): noise-free data put the root at 0, to rounding, at once. The
 * tolerance is the rounding level of I - F^T (D - mu)^-1 F, whose entries
 * are of order 1. */
static subsfm_status depth_update_secular(double *lam, double *mu_out, double hmin, const double *B,
                                          const double *E, int n, const sf_proj_depth_scratch *s)
{
    sf_dlr_matrix g;
    double mu = 0.0;
    subsfm_status st;
    if (!(hmin > 0.0)) return SUBSFM_ERR_DEGENERATE;
    depth_system(B, E, n, s);
    g.n = n;
    g.c = 12;
    g.d = s->h;
    g.Y = s->G;
    g.r = NULL;
    g.lower = 0.0;
    g.tolerance = 4e-16;
    st = sf_dlr_smallest_eigpair(s->v, &mu, &g, &s->dlr);
    if (st == SUBSFM_ERR_DEGENERATE) return SUBSFM_ERR_NO_CONVERGENCE; /* z = 0 */
    if (st != SUBSFM_OK) return st;
    if (mu_out) *mu_out = mu;
    return unit_positive(lam, s->v, n);
}

subsfm_status sf_proj_depth_update(double *lam, const double *B, const double *E, int n,
                                   const sf_proj_depth_scratch *s)
{
    double hmin = depth_diagonal(B, n, s);
    return depth_update_secular(lam, NULL, hmin, B, E, n, s);
}

/* Rayleigh quotient of the unit vector x: x^T diag(h) x - |F^T x|^2. */
static double rayleigh_quotient(const double *x, const double *B, const double *E, int n,
                                const sf_proj_depth_scratch *s)
{
    double t[12], q = 0.0;
    int j, c;
    for (j = 0; j < n; ++j) q += s->h[j] * x[j] * x[j];
    f_transpose_times(t, x, B, E, n);
    for (c = 0; c < 12; ++c) q -= t[c] * t[c];
    return q;
}

/* Factor I - K(shift) into s->K (Cholesky); fails exactly when the shift is
 * not below every eigenvalue of M (to rounding). */
static subsfm_status factor_shifted(double shift, const double *B, const double *E, int n,
                                    const sf_proj_depth_scratch *s)
{
    int c, r;
    shifted_gram(shift, B, E, n, s);
    for (c = 0; c < 12; ++c)
        for (r = 0; r < 12; ++r) s->K[(size_t)c * 12 + r] = (r == c) - s->K[(size_t)c * 12 + r];
    return sf_cholesky(12, s->K, 12);
}

/* One step y <- (M - shift)^-1 x = D_s^-1 (x + F (I - K)^-1 F^T D_s^-1 x)
 * (Woodbury; d = diag(D_s^-1)), normalised to unit length and a positive
 * sum; returns |y - x| (INFINITY on failure). x and y distinct. */
static double inverse_step(double *y, const double *x, const double *d, const double *B, const double *E,
                           int n, const sf_proj_depth_scratch *s)
{
    double z[12], ss = 0.0, sum = 0.0, change = 0.0, scale;
    int j;
    scaled_column(y, x, d, n);
    f_transpose_times(z, y, B, E, n);
    if (sf_cholesky_solve(12, 1, s->K, 12, z, 12) != SUBSFM_OK) return INFINITY;
    add_scaled_f_times(y, d, z, B, E, n);
    for (j = 0; j < n; ++j) {
        ss += y[j] * y[j];
        sum += y[j];
    }
    if (!(ss > 0.0) || !isfinite(ss)) return INFINITY;
    scale = (sum < 0.0 ? -1.0 : 1.0) / sqrt(ss);
    for (j = 0; j < n; ++j) {
        double dj;
        y[j] *= scale;
        dj = y[j] - x[j];
        change += dj * dj;
    }
    return sqrt(change);
}

#define WARM_MAX_STEPS 40
#define WARM_MAX_SHIFTS 4

/* Inverse iteration from the unit vector in v column 1 with the factor of
 * I - K(shift) in s->K; 1 when it converged (result in lam). The error of
 * the iterate after a step is about r / (1 - r) times that step's change, r
 * the measured contraction (ratio of successive changes): it stops once that
 * is below 1e-15, or at the rounding floor (the change stopped falling). */
static int inverse_iteration(double *lam, double shift, const double *B, const double *E, int n,
                             const sf_proj_depth_scratch *s)
{
    double *d = s->v, *x = s->v + (size_t)n, *y = s->v + (size_t)2 * n, prev = INFINITY;
    int it, j;
    for (j = 0; j < n; ++j) d[j] = 1.0 / (s->h[j] - shift);
    for (it = 0; it < WARM_MAX_STEPS; ++it) {
        double dx = inverse_step(y, x, d, B, E, n, s), *swap, r;
        if (!(dx < INFINITY)) return 0;
        swap = x, x = y, y = swap;
        r = dx / prev; /* 0 after the first step: no contraction measured yet */
        if (dx <= 1e-15 || (it > 0 && ((r < 0.5 && r / (1.0 - r) * dx <= 1e-15) || (dx <= 1e-11 && r > 0.5)))) {
            memcpy(lam, x, sizeof(double) * (size_t)n);
            return 1;
        }
        prev = dx;
    }
    return 0;
}

subsfm_status sf_proj_depth_update_warm(double *lam, double *mu, const double *start, const double *B,
                                        const double *E, int n, const sf_proj_depth_scratch *s)
{
    double hmin = depth_diagonal(B, n, s), *x = s->v + (size_t)n, shift, q;
    int attempt;
    if (!(hmin > 0.0)) return SUBSFM_ERR_DEGENERATE;
    if (!(*mu >= 0.0) || !(*mu < hmin) || unit_positive(x, start, n) != SUBSFM_OK)
        return depth_update_secular(lam, mu, hmin, B, E, n, s);
    /* mu* <= the Rayleigh quotient of any vector; aim just below the smaller
     * of that and the previous eigenvalue */
    q = rayleigh_quotient(x, B, E, n, s);
    shift = 0.95 * (q < *mu ? q : *mu) - 1e-6 * hmin;
    for (attempt = 0; attempt < WARM_MAX_SHIFTS; ++attempt) {
        if (factor_shifted(shift, B, E, n, s) == SUBSFM_OK) break;
        shift = (shift > 0.0 ? 0.5 * shift : 2.0 * shift) - 1e-3 * hmin;
    }
    /* x (v column 1) is intact: factor_shifted writes v column 0 only */
    if (attempt == WARM_MAX_SHIFTS || !inverse_iteration(lam, shift, B, E, n, s))
        return depth_update_secular(lam, mu, hmin, B, E, n, s);
    q = rayleigh_quotient(lam, B, E, n, s);
    *mu = q > 0.0 ? q : 0.0;
    return SUBSFM_OK;
}
