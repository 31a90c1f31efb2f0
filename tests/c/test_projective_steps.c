/* test_projective_steps.c - the internal steps of the projective solver
 * against their definitions: the warm depth update (inverse iteration) and
 * the cold one (secular equation) give the same smallest eigenvector of
 * (38); the Gram-matrix leading subspace equals the SVD's; the centred
 * Cholesky-QR image basis equals Gram-Schmidt's; the partial eigen-solver
 * of the Gram matrix gives the full solver's leading eigenpairs; the warm
 * block iteration certifies the Gram path's subspace. */
#include <check.h>
#include "testutil.h"
#include "projective/proj.h"
#include "core/linalg.h"
#include "core/kernels.h"
#include "core/dlr.h"
#include <float.h>
#include <math.h>
#include <string.h>

#define N 40
#define M 6

typedef struct fixture {
    double u[M * N * 2], B[N * 3], E[N * 4], lam[N];
    tu_buffer ws;
} fixture;

/* A section 5.1 scene, the basis of image 0, and an orthonormal E close to
 * the true depth space (the true X^T plus noise, orthonormalised). */
static void make_fixture(fixture *f, double noise, uint64_t seed)
{
    subsfm_proj_scene_options o;
    double X[4 * N];
    int j, a, b;
    subsfm_proj_scene_options_init(&o);
    o.n = N;
    o.m = M;
    o.noise_px = noise;
    o.seed = seed;
    ck_assert_int_eq(subsfm_proj_scene_generate(f->u, NULL, X, &o), SUBSFM_OK);
    ck_assert_int_eq(sf_proj_image_basis(f->B, f->u, NULL, N), SUBSFM_OK);
    for (a = 0; a < 4; ++a)
        for (j = 0; j < N; ++j) f->E[a * N + j] = X[a * N + j] / (a == 3 ? 1.0 : 400.0) + 1e-3 * sin(7.0 * j + a);
    for (a = 0; a < 4; ++a) {
        double *ea = f->E + a * N, norm = 0.0;
        for (b = 0; b < a; ++b) {
            double d = 0.0;
            for (j = 0; j < N; ++j) d += ea[j] * f->E[b * N + j];
            for (j = 0; j < N; ++j) ea[j] -= d * f->E[b * N + j];
        }
        for (j = 0; j < N; ++j) norm += ea[j] * ea[j];
        for (j = 0; j < N; ++j) ea[j] /= sqrt(norm);
    }
}

static void layout(sf_proj_depth_scratch *s, fixture *f)
{
    sf_arena a;
    if (f->ws.ptr == NULL) f->ws = tu_alloc(1 << 16, 0);
    sf_arena_init(&a, f->ws.ptr, 1 << 16);
    sf_proj_depth_layout(&a, s, N);
    ck_assert(!a.exhausted);
}

/* lam^T M lam for M = sum_k diag(b_k) (I - E E^T) diag(b_k), formed directly. */
static double objective(const double *lam, const double *B, const double *E)
{
    double total = 0.0;
    int k, j, c;
    for (k = 0; k < 3; ++k) {
        double v[N], p[4];
        for (j = 0; j < N; ++j) v[j] = B[k * N + j] * lam[j];
        for (c = 0; c < 4; ++c) {
            p[c] = 0.0;
            for (j = 0; j < N; ++j) p[c] += E[c * N + j] * v[j];
        }
        for (j = 0; j < N; ++j) {
            double r = v[j];
            for (c = 0; c < 4; ++c) r -= E[c * N + j] * p[c];
            total += r * r;
        }
    }
    return total;
}

START_TEST(warm_and_cold_depth_updates_agree)
{
    static fixture f;
    static double cold[N], warm[N], start[N];
    sf_proj_depth_scratch s;
    double mu, noises[3] = { 0.0, 1.0, 5.0 };
    int t, j;
    for (t = 0; t < 3; ++t) {
        make_fixture(&f, noises[t], 11 + t);
        layout(&s, &f);
        ck_assert_int_eq(sf_proj_depth_update(cold, f.B, f.E, N, &s), SUBSFM_OK);
        /* from far (all ones, shift below 0) and from near (a perturbed answer) */
        for (j = 0; j < N; ++j) start[j] = 1.0;
        mu = 0.0;
        ck_assert_int_eq(sf_proj_depth_update_warm(warm, &mu, start, f.B, f.E, N, &s), SUBSFM_OK);
        ck_assert_double_lt(tu_max_abs_diff(cold, warm, N), 1e-10);
        ck_assert_double_eq_tol(mu, objective(warm, f.B, f.E), 1e-14);
        for (j = 0; j < N; ++j) start[j] = cold[j] * (1.0 + 1e-3 * cos(3.0 * j));
        mu *= 1.2; /* a previous eigenvalue above this one: the shift must come down */
        ck_assert_int_eq(sf_proj_depth_update_warm(warm, &mu, start, f.B, f.E, N, &s), SUBSFM_OK);
        ck_assert_double_lt(tu_max_abs_diff(cold, warm, N), 1e-10);
        /* no other unit vector does better: the answer is the minimum */
        for (j = 0; j < N; ++j) start[j] = warm[j] + 1e-4 * sin(5.0 * j);
        {
            double norm = 0.0;
            for (j = 0; j < N; ++j) norm += start[j] * start[j];
            for (j = 0; j < N; ++j) start[j] /= sqrt(norm);
        }
        ck_assert_double_ge(objective(start, f.B, f.E), objective(warm, f.B, f.E));
        /* an unknown previous eigenvalue falls back to the secular solve */
        mu = -1.0;
        ck_assert_int_eq(sf_proj_depth_update_warm(warm, &mu, start, f.B, f.E, N, &s), SUBSFM_OK);
        ck_assert_double_lt(tu_max_abs_diff(cold, warm, N), 1e-12);
        ck_assert_double_ge(mu, 0.0);
    }
    tu_free(&f.ws);
}
END_TEST

START_TEST(gram_subspace_equals_the_svd)
{
    static fixture f;
    static double A[N * 18], A2[N * 18], E[N * 4], U[N * 18], sv[18], work[4096];
    tu_buffer ws = tu_alloc(1 << 17, 0);
    sf_proj_gram g;
    sf_arena a;
    size_t lw = 0;
    double g4, g5;
    int i, c, cols[2] = { 18, 12 }, rows[2] = { N, 10 };
    make_fixture(&f, 1.0, 5);
    for (c = 0; c < 2; ++c) {
        int n = rows[c], k = cols[c], r, kk = n < k ? n : k;
        /* the stack of the first k / 3 images' bases at unit depths */
        for (i = 0; i < k / 3; ++i) ck_assert_int_eq(sf_proj_image_basis(A + i * 3 * n, f.u + i * N * 2, NULL, n), SUBSFM_OK);
        memcpy(A2, A, sizeof(double) * n * k);
        sf_arena_init(&a, ws.ptr, 1 << 17);
        ck_assert_int_eq(sf_proj_gram_layout(&a, &g, n, k), SUBSFM_OK);
        ck_assert(!a.exhausted);
        ck_assert_int_eq(sf_proj_leading_subspace(E, &g4, &g5, A, n, k, &g), SUBSFM_OK);
        ck_assert_int_eq(sf_svd_lwork('S', 'N', n, k, &lw), SUBSFM_OK);
        ck_assert_uint_le(lw, 4096);
        ck_assert_int_eq(sf_svd('S', 'N', n, k, A2, n, sv, U, n, NULL, 1, work, lw), SUBSFM_OK);
        ck_assert_double_eq_tol(g4, sv[3] * sv[3], 1e-13 * sv[0] * sv[0]);
        ck_assert_double_eq_tol(g5, sv[4] * sv[4], 1e-12 * sv[4] * sv[4] + 1e-15);
        /* the same subspace: |E^T u_r| = 1 for the four leading left vectors */
        for (r = 0; r < 4; ++r) {
            double p = 0.0;
            int q;
            for (q = 0; q < 4; ++q) {
                double d = 0.0;
                int j;
                for (j = 0; j < n; ++j) d += E[q * n + j] * U[r * n + j];
                p += d * d;
            }
            ck_assert_double_eq_tol(p, 1.0, 1e-12);
        }
        (void)kk;
    }
    tu_free(&ws);
}
END_TEST

/* The warm block iteration (proj_subspace.c) on a stack wide enough for it
 * (n = 300, c = 90): from the Gram path's block perturbed by 1e-3 it
 * certifies the same leading subspace, gamma_4, a lower bound of gamma_5
 * that the residual makes exact, and leaves the stack alone; on a stack
 * without a rank-4 structure (random images) it declines. */
#define WN 300
#define WC 90
START_TEST(warm_block_iteration_certifies_the_subspace)
{
    static double u[WC / 3 * WN * 2], A[WN * WC], A0[WN * WC], E[WN * 4], Eref[WN * 4];
    tu_buffer ws = tu_alloc(1 << 21, 0);
    subsfm_proj_scene_options o;
    sf_proj_gram g;
    sf_arena a;
    double g4, g5, g4r, g5r, g5x, dist = 0.0;
    int i, j, q, r, trial;
    subsfm_proj_scene_options_init(&o);
    o.n = WN;
    o.m = WC / 3;
    o.noise_px = 1.0;
    o.seed = 17;
    ck_assert_int_eq(subsfm_proj_scene_generate(u, NULL, NULL, &o), SUBSFM_OK);
    for (trial = 0; trial < 2; ++trial) {
        if (trial == 1) /* random images: no four-dimensional structure */
            for (j = 0; j < WC / 3 * WN * 2; ++j) u[j] = 500.0 * sin(1.7 * j + 0.3 * j * j);
        for (i = 0; i < WC / 3; ++i)
            ck_assert_int_eq(sf_proj_image_basis(A + i * 3 * WN, u + i * WN * 2, NULL, WN), SUBSFM_OK);
        memcpy(A0, A, sizeof A);
        sf_arena_init(&a, ws.ptr, 1 << 21);
        ck_assert_int_eq(sf_proj_gram_layout(&a, &g, WN, WC), SUBSFM_OK);
        sf_proj_gram_layout_block(&a, &g, WN, WC);
        ck_assert(!a.exhausted && g.Q != NULL);
        ck_assert_int_eq(sf_proj_leading_subspace(Eref, &g4r, &g5r, A, WN, WC, &g), SUBSFM_OK);
        memcpy(A, A0, sizeof A);
        /* the stored block, perturbed */
        for (q = 0; q < 5; ++q)
            for (j = 0; j < WN; ++j) g.Q[q * WN + j] += 1e-3 * sin(3.0 * j + q) / sqrt((double)WN);
        ck_assert(sf_proj_orthonormalise(g.Q, WN, 5));
        if (trial == 1) {
            ck_assert_int_eq(sf_proj_leading_subspace_warm(E, &g4, &g5, A, WN, WC, 1e-13, &g), 0);
            continue;
        }
        ck_assert_int_eq(sf_proj_leading_subspace_warm(E, &g4, &g5, A, WN, WC, 1e-13, &g), 1);
        ck_assert_int_eq(memcmp(A, A0, sizeof A), 0);
        /* the same subspace: E - Eref Eref^T E vanishes */
        for (q = 0; q < 4; ++q)
            for (j = 0; j < WN; ++j) {
                double v = E[q * WN + j];
                for (r = 0; r < 4; ++r) {
                    double d = 0.0;
                    int l;
                    for (l = 0; l < WN; ++l) d += Eref[r * WN + l] * E[q * WN + l];
                    v -= d * Eref[r * WN + j];
                }
                dist += v * v;
            }
        ck_assert_double_lt(sqrt(dist), 1e-12);
        ck_assert_double_eq_tol(g4, g4r, 1e-12 * g4r);
        ck_assert_double_le(g5, g5r * (1.0 + 1e-12));
        ck_assert_double_gt(g5, 0.5 * g5r);
        ck_assert_int_eq(sf_proj_residual_largest(&g5x, A, E, WN, WC, &g), SUBSFM_OK);
        ck_assert_double_eq_tol(g5x, g5r, 1e-10 * g5r);
    }
    tu_free(&ws);
}
END_TEST

START_TEST(cholesky_qr_basis_equals_gram_schmidt)
{
    static double u[N * 2], w[N], Q[N * 3], R[N * 3];
    int j, k, l;
    /* pixels far from the origin (an offset of 1e6) and uneven weights */
    for (j = 0; j < N; ++j) {
        u[2 * j] = 1e6 + 300.0 * sin(1.3 * j);
        u[2 * j + 1] = -2e5 + 200.0 * cos(0.7 * j * j);
        w[j] = 0.5 + 0.4 * sin(2.1 * j);
    }
    ck_assert_int_eq(sf_proj_image_basis(Q, u, w, N), SUBSFM_OK);
    /* reference: classical Gram-Schmidt, twice, on (w, w u, w v) */
    for (j = 0; j < N; ++j) { R[j] = w[j]; R[N + j] = w[j] * u[2 * j]; R[2 * N + j] = w[j] * u[2 * j + 1]; }
    for (k = 0; k < 3; ++k) {
        double *q = R + k * N, norm = 0.0;
        int pass;
        for (pass = 0; pass < 2; ++pass)
            for (l = 0; l < k; ++l) {
                double d = 0.0;
                for (j = 0; j < N; ++j) d += q[j] * R[l * N + j];
                for (j = 0; j < N; ++j) q[j] -= d * R[l * N + j];
            }
        for (j = 0; j < N; ++j) norm += q[j] * q[j];
        for (j = 0; j < N; ++j) q[j] /= sqrt(norm);
    }
    /* the same columns (positive diagonal of R in both) up to the offset's rounding */
    ck_assert_double_lt(tu_max_abs_diff(Q, R, N * 3), 1e-8);
    /* orthonormal to rounding */
    for (k = 0; k < 3; ++k)
        for (l = 0; l < 3; ++l) {
            double d = 0.0;
            for (j = 0; j < N; ++j) d += Q[k * N + j] * Q[l * N + j];
            ck_assert_double_eq_tol(d, k == l ? 1.0 : 0.0, 1e-14);
        }
    /* collinear points are still refused */
    for (j = 0; j < N; ++j) u[2 * j + 1] = 3.0 * u[2 * j] - 7.0;
    ck_assert_int_eq(sf_proj_image_basis(Q, u, w, N), SUBSFM_ERR_DEGENERATE);
}
END_TEST

/* The five largest eigenvalues and four leading vectors of the partial
 * solver against the full tridiagonal QL, on a rank-4-plus-noise Gram matrix
 * (the solver's case) and on one whose four leading eigenvalues are equal
 * (the inverse iteration must then re-orthogonalise). */
START_TEST(partial_eigensolver_matches_the_full_one)
{
    enum { K = 60, C = 90 };
    static double W[K * C], G[K * K], F[K * K], Z[K * 5], w[K], ev[5], work[8 * K];
    int kind, i, j, l, q;
    uint64_t state = 12345;
    for (kind = 0; kind < 2; ++kind) {
        for (i = 0; i < K * C; ++i) {
            state = state * 6364136223846793005ULL + 1442695040888963407ULL;
            W[i] = ((double)(state >> 11) / 9007199254740992.0 - 0.5) * 1e-3;
        }
        for (q = 0; q < 4; ++q) /* four strong directions: orthogonal, equal norms in kind 1 */
            for (l = 0; l < C; ++l) W[(q * 7) + K * l] += (kind ? (l % 4 == q ? 1.0 : 0.0) : (1.0 + q) * ((l * (q + 3)) % 5 - 2.0));
        for (i = 0; i < K; ++i)
            for (j = 0; j < K; ++j) {
                double d = 0.0;
                for (l = 0; l < C; ++l) d += W[i + K * l] * W[j + K * l];
                G[i + K * j] = F[i + K * j] = d;
            }
        ck_assert(sf_kernel_sym_eig(1, K, F, K, w, work));
        memcpy(W, G, sizeof(double) * K * K); /* keep G: the solver overwrites its input */
        ck_assert(sf_kernel_sym_eig_top(K, 5, 4, W, K, ev, Z, K, work));
        for (q = 0; q < 5; ++q) ck_assert_double_eq_tol(ev[q], w[K - 5 + q], 1e-13 * w[K - 1]);
        for (q = 1; q < 5; ++q) {
            double r = 0.0;
            for (i = 0; i < K; ++i) { /* |G z - lambda z| */
                double d = -ev[q] * Z[i + K * q];
                for (j = 0; j < K; ++j) d += G[i + K * j] * Z[j + K * q];
                r += d * d;
            }
            ck_assert_double_le(sqrt(r), 1e-12 * w[K - 1]);
            for (l = 1; l < 5; ++l) {
                double d = 0.0;
                for (i = 0; i < K; ++i) d += Z[i + K * q] * Z[i + K * l];
                ck_assert_double_eq_tol(d, q == l ? 1.0 : 0.0, 1e-12);
            }
        }
    }
}
END_TEST

/* Anderson's kept inner products (core/anderson.c): mixing after the pushes
 * of a long sequence (the products carried from mix to mix, the ring
 * wrapping around, two pushes without a mix between them, a reset in the
 * middle) gives the same bits as a history rebuilt from scratch with the
 * same pairs before each mix. */
/* The same bits where doubles are evaluated as doubles (FLT_EVAL_METHOD 0:
 * x86-64, ARM); on an x87 target (i386, FLT_EVAL_METHOD 2) a product kept in
 * memory is rounded to double while a fresh one may stay in an 80-bit
 * register, so the two mixes agree to rounding only (measured on i386 by
 * make check-targets). */
static void expect_same_mix(const double *kept, const double *fresh, int d)
{
    int i;
#if defined(FLT_EVAL_METHOD) && FLT_EVAL_METHOD == 0
    (void)i;
    ck_assert(memcmp(kept, fresh, (size_t)d * sizeof *kept) == 0);
#else
    for (i = 0; i < d; ++i)
        ck_assert_double_eq_tol(kept[i], fresh[i], 1e-13 * (1.0 + fabs(fresh[i])));
#endif
}

START_TEST(anderson_kept_products_equal_fresh_ones)
{
    enum { D = 37, STEPS = 19, DEPTH = 5 };
    static double x[STEPS][D], gx[STEPS][D], out_kept[D], out_fresh[D];
    static unsigned char ws_kept[1 << 14], ws_fresh[1 << 14];
    sf_anderson kept, fresh;
    sf_arena a;
    uint64_t state = 99;
    int t, i, first = 0;
    for (t = 0; t < STEPS; ++t)
        for (i = 0; i < D; ++i) {
            state = state * 6364136223846793005ULL + 1442695040888963407ULL;
            x[t][i] = (double)(state >> 11) / 9007199254740992.0;
            gx[t][i] = 0.5 * x[t][i] + 0.1 * sin((double)(i + t));
        }
    sf_arena_init(&a, ws_kept, sizeof ws_kept);
    ck_assert_int_eq(sf_anderson_layout(&a, &kept, DEPTH, D, SF_ANDERSON_NORMAL), SUBSFM_OK);
    sf_arena_init(&a, ws_fresh, sizeof ws_fresh);
    ck_assert_int_eq(sf_anderson_layout(&a, &fresh, DEPTH, D, SF_ANDERSON_NORMAL), SUBSFM_OK);
    ck_assert(!a.exhausted);
    for (t = 0; t < STEPS; ++t) {
        int r, ok_kept, ok_fresh;
        if (t == 11) { sf_anderson_reset(&kept); first = t; } /* a restart, as after a rejected step */
        sf_anderson_push(&kept, x[t], gx[t]);
        if (t == 9) continue; /* no mix: the next mix finds two new differences */
        sf_anderson_reset(&fresh);
        for (r = (t - DEPTH > first ? t - DEPTH : first); r <= t; ++r) sf_anderson_push(&fresh, x[r], gx[r]);
        ok_kept = sf_anderson_mix(out_kept, &kept);
        ok_fresh = sf_anderson_mix(out_fresh, &fresh);
        ck_assert_int_eq(ok_kept, ok_fresh);
        ck_assert_int_eq(ok_kept, t > first);
        if (ok_kept) expect_same_mix(out_kept, out_fresh, D);
    }
}
END_TEST

int main(void)
{
    Suite *s = suite_create("projective_steps");
    TCase *tc = tcase_create("core");
    tcase_add_test(tc, warm_and_cold_depth_updates_agree);
    tcase_add_test(tc, gram_subspace_equals_the_svd);
    tcase_add_test(tc, warm_block_iteration_certifies_the_subspace);
    tcase_add_test(tc, cholesky_qr_basis_equals_gram_schmidt);
    tcase_add_test(tc, partial_eigensolver_matches_the_full_one);
    tcase_add_test(tc, anderson_kept_products_equal_fresh_ones);
    suite_add_tcase(s, tc);
    return tu_run_suite(s);
}
