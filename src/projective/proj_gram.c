/* proj_gram.c - the leading four-dimensional subspace of the stacked image
 * bases (26)-(32) without a thin SVD: eigenvectors of the Gram matrix of the
 * smaller side of W^T (n x c, c = 3m).
 *
 * Conditioning. The Gram matrix squares the singular values: an eigenvalue
 * gamma_k = s_k^2 carries an absolute error of about eps gamma_1, so the four
 * leading eigenvectors (separated from the rest by gamma_4 - gamma_5, about
 * gamma_1 / 4 whenever the scene has its rank-4 structure) are as accurate
 * as the SVD's, but sigma_5 = gamma_5 loses its relative accuracy once it
 * falls below about 1e-8 gamma_1 (noise-free data: sigma_5 ~ 1e-31 would read
 * as ~1e-16). Then sigma_5 is recomputed from the residual R = W^T - E E^T W^T,
 * whose Gram matrix has the small eigenvalues at full relative accuracy
 * (their absolute error is eps |R|^2). */
#include "projective/proj.h"
#include "core/linalg.h"
#include "core/kernels.h"
#include <limits.h>
#include <math.h>
#include <string.h>

/* Below this ratio gamma_5 / gamma_1 sigma_5 comes from the residual. */
#define GRAM_ACCURATE_RATIO 1e-8

static void mirror_lower(double *G, int k)
{
    int c, r;
    for (c = 0; c < k; ++c)
        for (r = c + 1; r < k; ++r) G[(size_t)r * k + c] = G[(size_t)c * k + r];
}

/* x . y summed in two lanes, the even and the odd rows (an odd last row
 * joins the even lane), then added: the order of column_dots4x2 below. */
static double dot2(const double *x, const double *y, int n)
{
    double s0 = 0.0, s1 = 0.0;
    int l;
    for (l = 0; l + 1 < n; l += 2) {
        s0 += x[l] * y[l];
        s1 += x[l + 1] * y[l + 1];
    }
    if (l < n) s0 += x[l] * y[l];
    return s0 + s1;
}

/* The 4 x 2 block of dot products of columns a0..a0+3 with b0, b0+1 of A
 * (ld n) into out[r + 4 q], the same sums in the same order as dot2: the
 * two lanes map onto one vector register, eight of them hold the block. */
static void column_dots4x2(double out[8], const double *A, int n, int a0, int b0)
{
    const double *x0 = A + (size_t)a0 * n, *x1 = x0 + n, *x2 = x1 + n, *x3 = x2 + n;
    const double *y0 = A + (size_t)b0 * n, *y1 = y0 + n;
    double s[8][2] = { { 0.0 } };
    int l, q;
    for (l = 0; l + 1 < n; l += 2)
        for (q = 0; q < 2; ++q) {
            const double u0 = x0[l + q], u1 = x1[l + q], u2 = x2[l + q], u3 = x3[l + q];
            const double v0 = y0[l + q], v1 = y1[l + q];
            s[0][q] += u0 * v0; s[1][q] += u1 * v0; s[2][q] += u2 * v0; s[3][q] += u3 * v0;
            s[4][q] += u0 * v1; s[5][q] += u1 * v1; s[6][q] += u2 * v1; s[7][q] += u3 * v1;
        }
    if (l < n) {
        s[0][0] += x0[l] * y0[l]; s[1][0] += x1[l] * y0[l]; s[2][0] += x2[l] * y0[l]; s[3][0] += x3[l] * y0[l];
        s[4][0] += x0[l] * y1[l]; s[5][0] += x1[l] * y1[l]; s[6][0] += x2[l] * y1[l]; s[7][0] += x3[l] * y1[l];
    }
    for (q = 0; q < 8; ++q) out[q] = s[q][0] + s[q][1];
}

void sf_proj_column_gram(double *G, const double *A, int n, int c)
{
    int a, b, r, q;
    for (a = 0; a + 3 < c; a += 4) {
        for (b = 0; b + 1 < a + 4; b += 2) {
            double out[8];
            column_dots4x2(out, A, n, a, b);
            for (q = 0; q < 2; ++q)
                for (r = 0; r < 4; ++r)
                    if (a + r >= b + q) G[(size_t)(b + q) * c + a + r] = out[r + 4 * q];
        }
    }
    for (; a < c; ++a)
        for (b = 0; b <= a; ++b) G[(size_t)b * c + a] = dot2(A + (size_t)a * n, A + (size_t)b * n, n);
    mirror_lower(G, c);
}

/* Gram matrix of the smaller side of A (n x c) into G (k x k), both triangles. */
static int gram_of_smaller_side(double *G, const double *A, int n, int c)
{
    if (n <= c) {
        sf_syrk_lower('N', n, c, 1.0, A, n, 0.0, G, n);
        mirror_lower(G, n);
        return n;
    }
    sf_proj_column_gram(G, A, n, c);
    return c;
}

/* Orthonormalise the four columns of E (modified Gram-Schmidt). */
static subsfm_status orthonormalise4(double *E, int n)
{
    int a, b, j;
    for (a = 0; a < 4; ++a) {
        double *ea = E + (size_t)a * n, norm;
        for (b = 0; b < a; ++b) {
            const double *eb = E + (size_t)b * n;
            double d = sf_dot(ea, eb, (size_t)n);
            for (j = 0; j < n; ++j) ea[j] -= d * eb[j];
        }
        norm = sf_norm(ea, (size_t)n);
        if (!(norm > 0.0) || !isfinite(norm)) return SUBSFM_ERR_DEGENERATE;
        for (j = 0; j < n; ++j) ea[j] /= norm;
    }
    return SUBSFM_OK;
}

/* The block of the warm iteration: E and the fifth vector (in Q's column 4),
 * orthonormal; a fifth vector in span(E) (noise-free data) is replaced by
 * an alternating one. A block that cannot be made orthonormal is marked
 * with a NaN, so that the warm iteration declines it. */
static void seed_block(double *Q, const double *E, int n)
{
    int j;
    memcpy(Q, E, sizeof(double) * (size_t)n * 4);
    if (sf_proj_orthonormalise(Q, n, 5)) return;
    for (j = 0; j < n; ++j) Q[(size_t)4 * n + j] = (j & 1) ? -1.0 : 1.0 + 1.0 / (j + 1);
    if (!sf_proj_orthonormalise(Q, n, 5)) Q[0] = NAN;
}

int sf_proj_gram_size_ok(int n, int c)
{
    double k = n < c ? n : c;
    return k * k <= (double)INT_MAX;
}

subsfm_status sf_proj_gram_layout(sf_arena *a, sf_proj_gram *g, int n, int c)
{
    int k = n < c ? n : c;
    subsfm_status st = sf_sym_eig_top_lwork(k, &g->lwork, &g->liwork);
    if (st != SUBSFM_OK) return st;
    g->G = sf_arena_doubles(a, sf_size_mul((size_t)k, (size_t)k, &a->overflow));
    g->ev = sf_arena_doubles(a, 5);
    g->Z = sf_arena_doubles(a, (size_t)k * 5);
    g->C = sf_arena_doubles(a, (size_t)4 * c);
    g->work = sf_arena_doubles(a, g->lwork);
    g->iwork = sf_arena_ints(a, g->liwork);
    g->isuppz = sf_arena_ints(a, 10);
    g->Q = g->Y = g->Zb = g->X = NULL;
    return SUBSFM_OK;
}

void sf_proj_gram_layout_block(sf_arena *a, sf_proj_gram *g, int n, int c)
{
    if ((n < c ? n : c) < SF_PROJ_SUBSPACE_MIN_ORDER) return;
    g->Q = sf_arena_doubles(a, (size_t)n * 5);
    g->Y = sf_arena_doubles(a, (size_t)n * 5);
    g->Zb = sf_arena_doubles(a, (size_t)c * 5);
    g->X = sf_arena_doubles(a, (size_t)c * 5);
}

/* Below this order the full tridiagonal QL is cheaper than the partial
 * solver (its bisection costs about 60 Sturm sweeps per eigenvalue):
 * measured crossover k = 28 (full / partial 15 / 31 us at k = 15, 99 / 86 at
 * 30, 539 / 257 at 60). */
#define GRAM_PARTIAL_MIN_ORDER 32

/* The `count` largest eigenpairs of the k x k Gram matrix in g->G (for
 * count = 5 only the four leading vectors are used, five with g->Q): from k =
 * GRAM_PARTIAL_MIN_ORDER the library's partial symmetric solver
 * (core/kernel_eig.c: tridiagonalisation, bisection, inverse iteration; only
 * those four vectors are formed), below it the full one. */
static subsfm_status gram_top(int k, int count, const sf_proj_gram *g)
{
    if (k >= GRAM_PARTIAL_MIN_ORDER) {
        if (!sf_kernel_sym_eig_top(k, count, count == 5 ? (g->Q ? 5 : 4) : 0, g->G, k, g->ev, g->Z, k, g->work))
            return SUBSFM_ERR_LAPACK;
        return SUBSFM_OK;
    }
    return sf_sym_eig_top(k, count, g->G, k, g->ev, g->Z, k, g->isuppz, g->work, g->lwork, g->iwork,
                          g->liwork);
}

/* sigma_5 from the residual of W^T after removing span(E) (A is overwritten). */
subsfm_status sf_proj_residual_largest(double *gamma5, double *A, const double *E, int n, int c,
                                       const sf_proj_gram *g)
{
    int k;
    subsfm_status st;
    sf_gemm('T', 'N', 4, c, n, 1.0, E, n, A, n, 0.0, g->C, 4);
    sf_gemm('N', 'N', n, c, 4, -1.0, E, n, g->C, 4, 1.0, A, n);
    k = gram_of_smaller_side(g->G, A, n, c);
    if ((st = gram_top(k, 1, g)) != SUBSFM_OK) return st;
    *gamma5 = g->ev[0] > 0.0 ? g->ev[0] : 0.0;
    return SUBSFM_OK;
}

subsfm_status sf_proj_leading_subspace(double *E, double *gamma4, double *gamma5, double *A, int n,
                                       int c, const sf_proj_gram *g)
{
    int k, q, j;
    double gamma1;
    subsfm_status st;
    k = gram_of_smaller_side(g->G, A, n, c);
    if ((st = gram_top(k, 5, g)) != SUBSFM_OK) return st;
    /* ascending eigenvalues: the leading four are the last, E in descending order */
    if (k == n) {
        for (q = 0; q < 4; ++q) memcpy(E + (size_t)q * n, g->Z + (size_t)(4 - q) * k, sizeof(double) * (size_t)n);
        if (g->Q) memcpy(g->Q + (size_t)4 * n, g->Z, sizeof(double) * (size_t)n);
    } else {
        /* e_q = W^T v_q / s_q: the four products in one pass over W^T, the
         * vectors in descending order first (into C, 4 x c is room for c x 4) */
        for (q = 0; q < 4; ++q) {
            double s = sqrt(g->ev[4 - q]);
            if (!(s > 0.0)) return SUBSFM_ERR_DEGENERATE;
            for (j = 0; j < c; ++j) g->C[(size_t)q * c + j] = g->Z[(size_t)(4 - q) * k + j] / s;
        }
        sf_gemm('N', 'N', n, 4, c, 1.0, A, n, g->C, c, 0.0, E, n);
        if (g->Q) {
            /* the fifth vector's direction for the block (its scale is
             * irrelevant: the block is orthonormalised below) */
            sf_gemm('N', 'N', n, 1, c, 1.0, A, n, g->Z, c, 0.0, g->Q + (size_t)4 * n, n);
        }
    }
    gamma1 = g->ev[4];
    *gamma4 = g->ev[1];
    *gamma5 = g->ev[0] > 0.0 ? g->ev[0] : 0.0;
    if (k != n && (st = orthonormalise4(E, n)) != SUBSFM_OK) return st;
    if (g->Q) seed_block(g->Q, E, n);
    for (j = 0; j < 4 * n; ++j)
        if (!isfinite(E[j])) return SUBSFM_ERR_NO_CONVERGENCE;
    if (*gamma5 <= GRAM_ACCURATE_RATIO * gamma1) return sf_proj_residual_largest(gamma5, A, E, n, c, g);
    return SUBSFM_OK;
}
