/* test_projective.c - Check suite for src/projective and the projective
 * evaluation helpers of src/eval (paper 001). */
#include "testutil.h"
#include <stddef.h>
#ifndef SUBSFM_ASAN
#include "alloc_count.h"
#endif

#define MAXM 24
#define MAXN 40

typedef struct scene { int m, n; double u[MAXM * MAXN * 2], P[MAXM * 12], X[4 * MAXN]; } scene;

static void make_scene(scene *s, int m, int n, int slow, double noise, uint64_t seed)
{
    subsfm_proj_scene_options o;
    subsfm_proj_scene_options_init(&o);
    o.m = m;
    o.n = n;
    o.slowly_varying = slow;
    o.noise_px = noise;
    o.seed = seed;
    s->m = m;
    s->n = n;
    ck_assert_int_eq(subsfm_proj_scene_generate(s->u, s->P, s->X, &o), SUBSFM_OK);
}

typedef struct solved {
    double P[MAXM * 12], X[4 * MAXN], depths[MAXM * MAXN], hist[400];
    subsfm_proj_info info;
    subsfm_status st;
} solved;

static void solve(solved *r, const double *u, int m, int n, const subsfm_proj_options *o)
{
    size_t need = 0;
    tu_buffer w;
    ck_assert_int_eq(subsfm_proj_workspace_size(&need, m, n, o), SUBSFM_OK);
    w = tu_alloc(need, 0);
    r->info.struct_size = sizeof r->info;
    r->st = subsfm_proj_solve(r->P, r->X, r->depths, r->hist, &r->info, u, m, n, o, w.ptr, need);
    tu_free(&w);
}

/* Largest principal-angle sine between the row spaces of two 4 x n matrices
 * with orthonormal rows: || (I - A^T A) B^T ||_2 bounded by the Frobenius norm. */
static double subspace_distance(const double *A, const double *B, int n)
{
    double ss = 0.0;
    int r, j, k;
    for (r = 0; r < 4; ++r) {
        double c[4];
        for (k = 0; k < 4; ++k) {
            c[k] = 0.0;
            for (j = 0; j < n; ++j) c[k] += A[k * n + j] * B[r * n + j];
        }
        for (j = 0; j < n; ++j) {
            double v = B[r * n + j];
            for (k = 0; k < 4; ++k) v -= c[k] * A[k * n + j];
            ss += v * v;
        }
    }
    return sqrt(ss);
}

START_TEST(noise_free_sigma_hat_below_1e8)
{
    static scene s;
    static solved r;
    int slow;
    for (slow = 0; slow < 2; ++slow) {
        make_scene(&s, 10, 15, slow, 0.0, 11 + slow);
        solve(&r, s.u, s.m, s.n, NULL);
        ck_assert_int_eq(r.st, SUBSFM_OK);
        ck_assert_int_eq(r.info.converged, 1);
        ck_assert_double_lt(r.info.sigma_hat, 1e-8);
        ck_assert_double_lt(r.info.proximity, 1e-18);
        ck_assert_int_le(r.info.iterations, 60);
        /* history decreases overall and its last entry is the proximity */
        ck_assert_double_eq(r.hist[r.info.iterations - 1], r.info.proximity);
        ck_assert_double_lt(r.hist[r.info.iterations - 1], 1e-6 * r.hist[0]);
    }
}
END_TEST

START_TEST(cameras_and_depths_reproduce_the_images)
{
    static scene s;
    static solved r;
    int i, j, c, k;
    double worst = 0.0;
    make_scene(&s, 8, 20, 0, 0.0, 5);
    solve(&r, s.u, s.m, s.n, NULL);
    ck_assert_int_eq(r.st, SUBSFM_OK);
    /* depths[i][j] (u_ij, 1) = P_i X_j to rounding, after convergence */
    for (i = 0; i < s.m; ++i)
        for (j = 0; j < s.n; ++j)
            for (k = 0; k < 3; ++k) {
                double px = 0.0, lhs = k < 2 ? s.u[(i * s.n + j) * 2 + k] : 1.0;
                for (c = 0; c < 4; ++c) px += r.P[i * 12 + k * 4 + c] * r.X[c * s.n + j];
                lhs *= r.depths[i * s.n + j];
                if (fabs(px - lhs) > worst) worst = fabs(px - lhs);
            }
    ck_assert_double_lt(worst, 1e-8);
    /* Euclidean fit and invariant against the truth */
    {
        double rms = -1.0, inv_true = 0.0, inv_est = 0.0, M[16], Xf[3 * MAXN];
        ck_assert_int_eq(subsfm_proj_euclidean_fit(&rms, M, Xf, r.X, s.X, s.n), SUBSFM_OK);
        ck_assert_double_lt(rms, 1e-6);
        ck_assert_int_eq(subsfm_proj_invariant(&inv_true, s.X, s.n), SUBSFM_OK);
        ck_assert_int_eq(subsfm_proj_invariant(&inv_est, r.X, s.n), SUBSFM_OK);
        ck_assert_double_eq_tol(inv_true, inv_est, 1e-8 * fabs(inv_true));
    }
}
END_TEST

START_TEST(noisy_sigma_hat_close_to_sigma)
{
    static scene s;
    static solved r;
    make_scene(&s, 10, 15, 0, 1.0, 21);
    solve(&r, s.u, s.m, s.n, NULL);
    ck_assert_int_eq(r.st, SUBSFM_OK);
    ck_assert_double_gt(r.info.sigma_hat, 0.7);
    ck_assert_double_lt(r.info.sigma_hat, 1.4);
    ck_assert_double_gt(r.info.proximity_ratio, 0.0);
    ck_assert_double_lt(r.info.proximity_ratio, 0.1);
}
END_TEST

START_TEST(invariant_to_affine_image_changes_and_point_order)
{
    static scene s;
    static solved a, b;
    static double u2[MAXM * MAXN * 2], X2[4 * MAXN];
    int perm[MAXN], i, j, k;
    make_scene(&s, 10, 15, 0, 0.5, 31);
    solve(&a, s.u, s.m, s.n, NULL);
    ck_assert_int_eq(a.st, SUBSFM_OK);
    for (j = 0; j < s.n; ++j) perm[j] = (7 * j + 3) % s.n;
    for (i = 0; i < s.m; ++i) {
        double A[6] = { 1.3 + 0.1 * i, -0.4, 50.0 * i, 0.2, 0.7, -30.0 };
        for (j = 0; j < s.n; ++j) {
            const double *p = s.u + (i * s.n + perm[j]) * 2;
            u2[(i * s.n + j) * 2] = A[0] * p[0] + A[1] * p[1] + A[2];
            u2[(i * s.n + j) * 2 + 1] = A[3] * p[0] + A[4] * p[1] + A[5];
        }
    }
    solve(&b, u2, s.m, s.n, NULL);
    ck_assert_int_eq(b.st, SUBSFM_OK);
    /* the same depth space (so the same reconstruction up to a projective
     * transformation) and the same depths, after undoing the permutation */
    for (k = 0; k < 4; ++k)
        for (j = 0; j < s.n; ++j) X2[k * s.n + perm[j]] = b.X[k * s.n + j];
    ck_assert_double_lt(subspace_distance(a.X, X2, s.n), 1e-9);
    for (i = 0; i < s.m; ++i)
        for (j = 0; j < s.n; ++j)
            ck_assert_double_eq_tol(a.depths[i * s.n + perm[j]], b.depths[i * s.n + j], 1e-8);
    ck_assert_double_eq_tol(a.info.proximity, b.info.proximity, 1e-9 * a.info.proximity);
}
END_TEST

/* A stack wide enough for the warm block iteration (n = 120, 3m = 72):
 * the batch solve equals the dual form's dense eigenproblems (the same
 * iterations, depths and sigma-hat to 1e-9, the final proximity to 1e-9
 * relative: exact, not the iteration's estimate; x87 doubles move it by
 * more than 1e-12), and noise-free it recovers the scene to rounding. */
#define BN 120
#define BM 24
START_TEST(block_iteration_solve_equals_dual)
{
    static double u[BM * BN * 2], dp[BM * BN], dd[BM * BN], hp[200], hd[200];
    subsfm_proj_scene_options so;
    subsfm_proj_options o;
    subsfm_proj_info ip, id;
    size_t need = 0;
    tu_buffer w;
    int dual, noisy;
    for (noisy = 0; noisy < 2; ++noisy) {
        subsfm_proj_scene_options_init(&so);
        so.n = BN;
        so.m = BM;
        so.noise_px = noisy ? 1.0 : 0.0;
        so.seed = 29;
        ck_assert_int_eq(subsfm_proj_scene_generate(u, NULL, NULL, &so), SUBSFM_OK);
        for (dual = 0; dual < 1 + noisy; ++dual) {
            subsfm_proj_info *info = dual ? &id : &ip;
            subsfm_proj_options_init(&o);
            o.dual = dual;
            ck_assert_int_eq(subsfm_proj_workspace_size(&need, BM, BN, &o), SUBSFM_OK);
            w = tu_alloc(need, 0);
            info->struct_size = sizeof *info;
            ck_assert_int_eq(subsfm_proj_solve(NULL, NULL, dual ? dd : dp, dual ? hd : hp, info, u, BM, BN, &o,
                                               w.ptr, need),
                             SUBSFM_OK);
            tu_free(&w);
        }
        ck_assert_double_eq(hp[ip.iterations - 1], ip.proximity);
        if (!noisy) {
            ck_assert_double_lt(ip.sigma_hat, 1e-8);
            ck_assert_double_lt(ip.proximity, 1e-18);
            continue;
        }
        ck_assert_int_eq(ip.iterations, id.iterations);
        ck_assert_double_lt(tu_max_abs_diff(dp, dd, (size_t)BM * BN), 1e-9);
        ck_assert_double_eq_tol(ip.sigma_hat, id.sigma_hat, 1e-9);
        ck_assert_double_eq_tol(ip.proximity, id.proximity, 1e-9 * id.proximity);
    }
}
END_TEST

START_TEST(dual_form_equals_primal)
{
    static scene s;
    static solved p, d;
    subsfm_proj_options o;
    int k;
    make_scene(&s, 10, 15, 0, 1.0, 41);
    solve(&p, s.u, s.m, s.n, NULL);
    subsfm_proj_options_init(&o);
    o.dual = 1;
    solve(&d, s.u, s.m, s.n, &o);
    ck_assert_int_eq(p.st, SUBSFM_OK);
    ck_assert_int_eq(d.st, SUBSFM_OK);
    ck_assert_int_eq(p.info.iterations, d.info.iterations);
    ck_assert_double_lt(subspace_distance(p.X, d.X, s.n), 1e-9);
    ck_assert_double_lt(tu_max_abs_diff(p.depths, d.depths, (size_t)s.m * s.n), 1e-9);
    ck_assert_double_eq_tol(p.info.sigma_hat, d.info.sigma_hat, 1e-9);
    for (k = 0; k < p.info.iterations; ++k) ck_assert_double_eq_tol(p.hist[k], d.hist[k], 1e-12);
    /* the dual form refuses more points than its limit */
    {
        size_t need;
        ck_assert_int_eq(subsfm_proj_workspace_size(&need, 10, SUBSFM_PROJ_DUAL_MAX_POINTS + 1, &o),
                         SUBSFM_ERR_BAD_SIZE);
    }
}
END_TEST

START_TEST(kinetic_and_relative_depths)
{
    static scene s;
    static solved b, k, r;
    subsfm_proj_options o;
    int j;
    make_scene(&s, 10, 15, 0, 0.0, 51);
    solve(&b, s.u, s.m, s.n, NULL);
    subsfm_proj_options_init(&o);
    o.depths = SUBSFM_PROJ_DEPTHS_KINETIC;
    solve(&k, s.u, s.m, s.n, &o);
    ck_assert_int_eq(k.st, SUBSFM_OK);
    ck_assert_double_lt(k.info.sigma_hat, 1e-8);
    for (j = 0; j < s.n; ++j) ck_assert_double_eq_tol(k.depths[j], 1.0, 1e-12); /* (36) */
    {
        /* another gauge, another representative: the same projective structure */
        double ib = 0.0, ik = 0.0;
        ck_assert_int_eq(subsfm_proj_invariant(&ib, b.X, s.n), SUBSFM_OK);
        ck_assert_int_eq(subsfm_proj_invariant(&ik, k.X, s.n), SUBSFM_OK);
        ck_assert_double_eq_tol(ib, ik, 1e-8 * fabs(ib));
    }
    o.depths = SUBSFM_PROJ_DEPTHS_RELATIVE;
    o.max_iterations = 300;
    solve(&r, s.u, s.m, s.n, &o);
    ck_assert(r.st == SUBSFM_OK || r.st == SUBSFM_NOT_CONVERGED);
    ck_assert_double_lt(r.info.sigma_hat, 1e-6);
}
END_TEST

START_TEST(not_converged_is_reported)
{
    static scene s;
    static solved r;
    subsfm_proj_options o;
    make_scene(&s, 10, 15, 0, 0.0, 61);
    subsfm_proj_options_init(&o);
    o.max_iterations = 3;
    solve(&r, s.u, s.m, s.n, &o);
    ck_assert_int_eq(r.st, SUBSFM_NOT_CONVERGED);
    ck_assert_int_eq(r.info.iterations, 3);
    ck_assert_int_eq(r.info.converged, 0);
    ck_assert(isfinite(r.info.sigma_hat));
}
END_TEST

START_TEST(degenerate_scenes)
{
    static scene s;
    static solved r;
    static double u[MAXM * MAXN * 2];
    int i, j;
    make_scene(&s, 6, 12, 0, 0.0, 71);
    /* identical images */
    for (i = 0; i < s.m; ++i) memcpy(u + i * s.n * 2, s.u, sizeof(double) * s.n * 2);
    solve(&r, u, s.m, s.n, NULL);
    ck_assert_int_eq(r.st, SUBSFM_ERR_NO_MOTION);
    /* images related by affine maps: projectively equivalent, rank(T) = 3 */
    for (i = 0; i < s.m; ++i)
        for (j = 0; j < s.n; ++j) {
            u[(i * s.n + j) * 2] = (1.0 + 0.1 * i) * s.u[j * 2] + 3.0 * i;
            u[(i * s.n + j) * 2 + 1] = s.u[j * 2 + 1] - 0.05 * i * s.u[j * 2];
        }
    solve(&r, u, s.m, s.n, NULL);
    ck_assert_int_eq(r.st, SUBSFM_ERR_DEGENERATE);
    /* planar scene: project coplanar points through the true cameras */
    for (i = 0; i < s.m; ++i)
        for (j = 0; j < s.n; ++j) {
            double p[4], x[3];
            int k;
            p[0] = s.X[j];
            p[1] = s.X[s.n + j];
            p[2] = 0.3 * p[0] - 0.2 * p[1];
            p[3] = 1.0;
            for (k = 0; k < 3; ++k)
                x[k] = s.P[i * 12 + k * 4] * p[0] + s.P[i * 12 + k * 4 + 1] * p[1] +
                       s.P[i * 12 + k * 4 + 2] * p[2] + s.P[i * 12 + k * 4 + 3];
            u[(i * s.n + j) * 2] = x[0] / x[2];
            u[(i * s.n + j) * 2 + 1] = x[1] / x[2];
        }
    solve(&r, u, s.m, s.n, NULL);
    ck_assert_int_eq(r.st, SUBSFM_ERR_DEGENERATE);
    /* pure rotation: every camera centre at the same point, x = K_i R_i (X - C) */
    for (i = 0; i < s.m; ++i)
        for (j = 0; j < s.n; ++j) {
            double x[3];
            int k;
            for (k = 0; k < 3; ++k)
                x[k] = s.P[i * 12 + k * 4] * s.X[j] + s.P[i * 12 + k * 4 + 1] * s.X[s.n + j] +
                       s.P[i * 12 + k * 4 + 2] * (s.X[2 * s.n + j] + 2000.0);
            u[(i * s.n + j) * 2] = x[0] / x[2];
            u[(i * s.n + j) * 2 + 1] = x[1] / x[2];
        }
    solve(&r, u, s.m, s.n, NULL);
    ck_assert_int_eq(r.st, SUBSFM_ERR_DEGENERATE);
    /* collinear points in one image */
    memcpy(u, s.u, sizeof(double) * s.m * s.n * 2);
    for (j = 0; j < s.n; ++j) u[(2 * s.n + j) * 2 + 1] = 2.0 * u[(2 * s.n + j) * 2] + 1.0;
    solve(&r, u, s.m, s.n, NULL);
    ck_assert_int_eq(r.st, SUBSFM_ERR_DEGENERATE);
}
END_TEST

START_TEST(bad_inputs_get_their_statuses)
{
    static scene s;
    static double u[MAXM * MAXN * 2], P[MAXM * 12], X[4 * MAXN];
    subsfm_proj_options o;
    subsfm_proj_info info;
    size_t need = 0;
    tu_buffer w;
    make_scene(&s, 6, 12, 0, 0.0, 81);
    ck_assert_int_eq(subsfm_proj_workspace_size(NULL, 6, 12, NULL), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_proj_workspace_size(&need, 1, 12, NULL), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_proj_workspace_size(&need, 6, 5, NULL), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_proj_workspace_size(&need, 2, 7, NULL), SUBSFM_ERR_BAD_SIZE); /* d = 0 */
    ck_assert_int_eq(subsfm_proj_workspace_size(&need, 2, 8, NULL), SUBSFM_OK);
    subsfm_proj_options_init(&o);
    o.struct_size = 3;
    ck_assert_int_eq(subsfm_proj_workspace_size(&need, 6, 12, &o), SUBSFM_ERR_BAD_STRUCT_SIZE);
    subsfm_proj_options_init(&o);
    o.tolerance = 0.0;
    ck_assert_int_eq(subsfm_proj_workspace_size(&need, 6, 12, &o), SUBSFM_ERR_BAD_OPTION);
    subsfm_proj_options_init(&o);
    o.max_iterations = 0;
    ck_assert_int_eq(subsfm_proj_workspace_size(&need, 6, 12, &o), SUBSFM_ERR_BAD_OPTION);
    subsfm_proj_options_init(&o);
    o.depths = 7;
    ck_assert_int_eq(subsfm_proj_workspace_size(&need, 6, 12, &o), SUBSFM_ERR_BAD_OPTION);
    subsfm_proj_options_init(&o);
    o.dual = 2;
    ck_assert_int_eq(subsfm_proj_workspace_size(&need, 6, 12, &o), SUBSFM_ERR_BAD_OPTION);
    ck_assert_int_eq(subsfm_proj_workspace_size(&need, 1 << 30, 1 << 30, NULL), SUBSFM_ERR_BAD_SIZE);
    /* m n = 2^32 + 2^21 rows of the acceleration's least squares do not fit
     * LAPACK's int (a cast to int made them 2^21); the plain iteration has no
     * such matrix */
    ck_assert_int_eq(subsfm_proj_workspace_size(&need, 1 << 20, 4098, NULL), SUBSFM_ERR_BAD_SIZE);
    subsfm_proj_options_init(&o);
    o.acceleration = 0;
    ck_assert_int_eq(subsfm_proj_workspace_size(&need, 1 << 20, 4098, &o), TU_OK_IF_64BIT);
    if (TU_OK_IF_64BIT == SUBSFM_OK) ck_assert(need > (size_t)(1 << 20) * 4098 * 8);
    o.acceleration = 1;
    o.depths = SUBSFM_PROJ_DEPTHS_RELATIVE;
    ck_assert_int_eq(subsfm_proj_workspace_size(&need, 1 << 20, 4098, &o), TU_OK_IF_64BIT);
    /* every int-indexing limit is a count out of range (BAD_SIZE), never
     * SIZE_OVERFLOW (which means the bytes do not fit size_t): 12 n, 6 m and
     * the min(n, 3m)^2 Gram matrix of the stack (46341^2 > INT_MAX) */
    o.acceleration = 0;
    o.depths = SUBSFM_PROJ_DEPTHS_BALANCED;
    ck_assert_int_eq(subsfm_proj_workspace_size(&need, 46341, 46341, &o), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_proj_workspace_size(&need, 15447, 46341, &o), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_proj_workspace_size(&need, 15446, 46341, &o), TU_OK_IF_64BIT);
    ck_assert_int_eq(subsfm_proj_workspace_size(&need, 46341, 46340, &o), TU_OK_IF_64BIT);
    ck_assert_int_eq(subsfm_proj_workspace_size(&need, 10, 178956971, &o), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_proj_workspace_size(&need, 357913942, 10, &o), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_proj_stream_state_size(&need, 46341, 15447), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_proj_stream_state_size(&need, 46340, 15447), TU_OK_IF_64BIT);
    ck_assert_int_eq(subsfm_proj_stream_state_size(&need, 178956971, 2), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_proj_stream_state_size(&need, 10, 357913942), SUBSFM_ERR_BAD_SIZE);

    ck_assert_int_eq(subsfm_proj_workspace_size(&need, 6, 12, NULL), SUBSFM_OK);
    w = tu_alloc(need + 64, 0);
    info.struct_size = sizeof info;
    memcpy(u, s.u, sizeof(double) * 6 * 12 * 2);
    ck_assert_int_eq(subsfm_proj_solve(P, X, NULL, NULL, &info, NULL, 6, 12, NULL, w.ptr, need),
                     SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_proj_solve(P, X, NULL, NULL, NULL, u, 6, 12, NULL, w.ptr, need),
                     SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_proj_solve(P, X, NULL, NULL, &info, u, 6, 12, NULL, NULL, need),
                     SUBSFM_ERR_NULL_POINTER);
    info.struct_size = 5;
    ck_assert_int_eq(subsfm_proj_solve(P, X, NULL, NULL, &info, u, 6, 12, NULL, w.ptr, need),
                     SUBSFM_ERR_BAD_STRUCT_SIZE);
    info.struct_size = sizeof info;
    /* workspace one byte short, and misaligned */
    ck_assert_int_eq(subsfm_proj_solve(P, X, NULL, NULL, &info, u, 6, 12, NULL, w.ptr, need - 1),
                     SUBSFM_ERR_WORKSPACE_TOO_SMALL);
    ck_assert_int_eq(subsfm_proj_solve(P, X, NULL, NULL, &info, u, 6, 12, NULL,
                                       (unsigned char *)w.ptr + 8, need),
                     SUBSFM_ERR_WORKSPACE_MISALIGNED);
    /* non-finite input, duplicate tracks; outputs untouched on error */
    P[0] = 12345.0;
    u[7] = NAN;
    ck_assert_int_eq(subsfm_proj_solve(P, X, NULL, NULL, &info, u, 6, 12, NULL, w.ptr, need),
                     SUBSFM_ERR_NONFINITE);
    u[7] = INFINITY;
    ck_assert_int_eq(subsfm_proj_solve(P, X, NULL, NULL, &info, u, 6, 12, NULL, w.ptr, need),
                     SUBSFM_ERR_NONFINITE);
    memcpy(u, s.u, sizeof(double) * 6 * 12 * 2);
    {
        int i;
        for (i = 0; i < 6; ++i) {
            u[(i * 12 + 9) * 2] = u[(i * 12 + 4) * 2];
            u[(i * 12 + 9) * 2 + 1] = u[(i * 12 + 4) * 2 + 1];
        }
    }
    ck_assert_int_eq(subsfm_proj_solve(P, X, NULL, NULL, &info, u, 6, 12, NULL, w.ptr, need),
                     SUBSFM_ERR_DUPLICATE_POINTS);
    ck_assert_double_eq(P[0], 12345.0);
    tu_free(&w);
}
END_TEST

/* Solves twice (the first call warms OpenBLAS up) and returns the heap
 * allocations of the second; asserts both solves succeed. */
static long allocations_of_a_solve(double *P, double *X, const double *u, int m, int n,
                                   const subsfm_proj_options *o, void *work, size_t need)
{
    subsfm_proj_info info;
    long count = 0;
    int round;
    info.struct_size = sizeof info;
    for (round = 0; round < 2; ++round) {
        subsfm_status st;
#ifndef SUBSFM_ASAN
        ac_reset();
#endif
        st = subsfm_proj_solve(P, X, NULL, NULL, &info, u, m, n, o, work, need);
#ifndef SUBSFM_ASAN
        count = ac_count();
#endif
        ck_assert_int_eq(st, SUBSFM_OK);
    }
    return count;
}

START_TEST(solve_leaves_inputs_and_outside_buffer_alone)
{
    static scene s;
    static double ucopy[MAXM * MAXN * 2], P[MAXM * 12], X[4 * MAXN];
    subsfm_proj_options o;
    size_t need = 0, k;
    tu_buffer w;
    unsigned char *bytes;
    make_scene(&s, 10, 15, 0, 0.5, 91);
    memcpy(ucopy, s.u, sizeof(double) * 10 * 15 * 2);
    ck_assert_int_eq(subsfm_proj_workspace_size(&need, 10, 15, NULL), SUBSFM_OK);
    w = tu_alloc(need + 256, 0);
    bytes = (unsigned char *)w.ptr;
    memset(bytes, 0xA5, need + 256);
    ck_assert_int_eq(allocations_of_a_solve(P, X, s.u, 10, 15, NULL, w.ptr, need), 0);
    for (k = need; k < need + 256; ++k) ck_assert_uint_eq(bytes[k], 0xA5);
    ck_assert_int_eq(memcmp(ucopy, s.u, sizeof(double) * 10 * 15 * 2), 0);
    tu_free(&w);
    /* the dual form, likewise */
    subsfm_proj_options_init(&o);
    o.dual = 1;
    ck_assert_int_eq(subsfm_proj_workspace_size(&need, 10, 15, &o), SUBSFM_OK);
    w = tu_alloc(need, 0);
    ck_assert_int_eq(allocations_of_a_solve(P, X, s.u, 10, 15, &o, w.ptr, need), 0);
    tu_free(&w);
}
END_TEST

START_TEST(scene_generator_follows_the_setup)
{
    static scene s, s2;
    subsfm_proj_scene_options o;
    double umax = 0.0;
    int i, j, k;
    make_scene(&s, 10, 15, 0, 0.0, 3);
    make_scene(&s2, 10, 15, 0, 0.0, 3);
    ck_assert_int_eq(memcmp(s.u, s2.u, sizeof(double) * 10 * 15 * 2), 0); /* deterministic */
    for (j = 0; j < 15; ++j) {
        for (k = 0; k < 3; ++k) ck_assert_double_le(fabs(s.X[k * 15 + j]), 200.0);
        ck_assert_double_eq(s.X[3 * 15 + j], 1.0);
    }
    for (i = 0; i < 10; ++i)
        for (j = 0; j < 15; ++j) {
            double x[3];
            for (k = 0; k < 3; ++k)
                x[k] = s.P[i * 12 + k * 4] * s.X[j] + s.P[i * 12 + k * 4 + 1] * s.X[15 + j] +
                       s.P[i * 12 + k * 4 + 2] * s.X[30 + j] + s.P[i * 12 + k * 4 + 3];
            ck_assert_double_gt(x[2], 1000.0); /* in front, near distance 2000 */
            ck_assert_double_eq_tol(x[0] / x[2], s.u[(i * 15 + j) * 2], 1e-9);
            if (fabs(s.u[(i * 15 + j) * 2]) > umax) umax = fabs(s.u[(i * 15 + j) * 2]);
        }
    ck_assert_double_lt(umax, 600.0); /* "pixel values between -400 and 400" */
    /* noise level: residuals of a noisy copy */
    {
        static scene nz;
        double ss = 0.0;
        make_scene(&nz, 20, 40, 0, 2.0, 3);
        make_scene(&s2, 20, 40, 0, 0.0, 3);
        for (k = 0; k < 20 * 40 * 2; ++k) ss += (nz.u[k] - s2.u[k]) * (nz.u[k] - s2.u[k]);
        ck_assert_double_eq_tol(sqrt(ss / (20 * 40 * 2)), 2.0, 0.15);
    }
    /* slowly varying: consecutive images differ by a few pixels only */
    {
        double step = 0.0;
        make_scene(&s2, 20, 15, 1, 0.0, 4);
        for (i = 0; i + 1 < 20; ++i)
            for (j = 0; j < 15; ++j)
                for (k = 0; k < 2; ++k) {
                    double d = fabs(s2.u[((i + 1) * 15 + j) * 2 + k] - s2.u[(i * 15 + j) * 2 + k]);
                    if (d > step) step = d;
                }
        ck_assert_double_lt(step, 60.0);
        ck_assert_double_gt(step, 0.5);
    }
    subsfm_proj_scene_options_init(&o);
    ck_assert_int_eq(subsfm_proj_scene_generate(NULL, NULL, NULL, &o), SUBSFM_ERR_NULL_POINTER);
    o.distance = 100.0;
    ck_assert_int_eq(subsfm_proj_scene_generate(s.u, NULL, NULL, &o), SUBSFM_ERR_BAD_OPTION);
    subsfm_proj_scene_options_init(&o);
    o.n = 0;
    ck_assert_int_eq(subsfm_proj_scene_generate(s.u, NULL, NULL, &o), SUBSFM_ERR_BAD_SIZE);
    subsfm_proj_scene_options_init(&o);
    o.struct_size = 1;
    ck_assert_int_eq(subsfm_proj_scene_generate(s.u, NULL, NULL, &o), SUBSFM_ERR_BAD_STRUCT_SIZE);
    subsfm_proj_scene_options_init(&o);
    o.noise_px = -1.0;
    ck_assert_int_eq(subsfm_proj_scene_generate(s.u, NULL, NULL, &o), SUBSFM_ERR_BAD_OPTION);
    /* finite options whose products overflow (f = 1e308 + 1e308 N(0, 1), or
     * K times a 1e300 cube): the pixels came back Inf or NaN with SUBSFM_OK;
     * now every real option is at most 1e100 in magnitude */
    subsfm_proj_scene_options_init(&o);
    o.focal_mean = 1e308;
    o.focal_std = 1e308;
    s.u[0] = 12345.0;
    ck_assert_int_eq(subsfm_proj_scene_generate(s.u, NULL, NULL, &o), SUBSFM_ERR_BAD_OPTION);
    ck_assert_double_eq(s.u[0], 12345.0);
    subsfm_proj_scene_options_init(&o);
    o.box_side = 1e300;
    o.distance = 1e301;
    o.focal_mean = 1e10;
    ck_assert_int_eq(subsfm_proj_scene_generate(s.u, NULL, NULL, &o), SUBSFM_ERR_BAD_OPTION);
    subsfm_proj_scene_options_init(&o);
    o.noise_px = 1e200; /* beyond the documented 1e100 */
    ck_assert_int_eq(subsfm_proj_scene_generate(s.u, NULL, NULL, &o), SUBSFM_ERR_BAD_OPTION);
    subsfm_proj_scene_options_init(&o);
    o.focal_mean = 1e90; /* large but within the documented range */
    ck_assert_int_eq(subsfm_proj_scene_generate(s.u, NULL, NULL, &o), SUBSFM_OK);
    ck_assert(isfinite(s.u[0]) && isfinite(s.u[1]));
}
END_TEST

START_TEST(eval_helpers_statuses)
{
    double X[4 * 8], XE[4 * 8], rms, inv;
    int j, k;
    for (j = 0; j < 8; ++j) {
        for (k = 0; k < 3; ++k) XE[k * 8 + j] = sin(1.0 + 3 * j + 7 * k + 0.5 * j * j * k) * 100.0;
        XE[3 * 8 + j] = 1.0;
    }
    /* an exact projective image of XE is fitted exactly */
    for (j = 0; j < 8; ++j)
        for (k = 0; k < 4; ++k)
            X[k * 8 + j] = 0.5 * (2.0 + k) * (XE[((k + 1) % 4) * 8 + j] + 0.01 * (k + 1) * XE[k * 8 + j]) *
                           (1.0 + 0.1 * j);
    ck_assert_int_eq(subsfm_proj_euclidean_fit(&rms, NULL, NULL, X, XE, 8), SUBSFM_OK);
    ck_assert_double_lt(rms, 1e-8);
    ck_assert_int_eq(subsfm_proj_invariant(&inv, XE, 8), SUBSFM_OK);
    {
        double inv2;
        ck_assert_int_eq(subsfm_proj_invariant(&inv2, X, 8), SUBSFM_OK);
        ck_assert_double_eq_tol(inv, inv2, 1e-10 * fabs(inv));
    }
    ck_assert_int_eq(subsfm_proj_euclidean_fit(NULL, NULL, NULL, X, XE, 8), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_proj_euclidean_fit(&rms, NULL, NULL, X, XE, 4), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_proj_invariant(&inv, X, 5), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_proj_invariant(NULL, X, 8), SUBSFM_ERR_NULL_POINTER);
    XE[3 * 8 + 2] = 0.0;
    ck_assert_int_eq(subsfm_proj_euclidean_fit(&rms, NULL, NULL, X, XE, 8), SUBSFM_ERR_POINT_AT_INFINITY);
    X[5] = NAN;
    ck_assert_int_eq(subsfm_proj_euclidean_fit(&rms, NULL, NULL, X, XE, 8), SUBSFM_ERR_NONFINITE);
    ck_assert_int_eq(subsfm_proj_invariant(&inv, X, 8), SUBSFM_ERR_NONFINITE);
    /* point 5 on the plane of points 1, 2, 3: degenerate basis */
    for (k = 0; k < 4; ++k) X[k * 8 + 4] = X[k * 8 + 0] + 2.0 * X[k * 8 + 1] - X[k * 8 + 2];
    X[5] = 1.0;
    ck_assert_int_eq(subsfm_proj_invariant(&inv, X, 8), SUBSFM_ERR_DEGENERATE);
    for (k = 0; k < 4; ++k) X[k * 8 + 3] = X[k * 8 + 0] - X[k * 8 + 1];
    ck_assert_int_eq(subsfm_proj_invariant(&inv, X, 8), SUBSFM_ERR_DEGENERATE);
}
END_TEST


static void *new_stream(tu_buffer *buf, int n, int cap, const subsfm_proj_stream_options *o)
{
    size_t need = 0;
    ck_assert_int_eq(subsfm_proj_stream_state_size(&need, n, cap), SUBSFM_OK);
    *buf = tu_alloc(need, 0);
    ck_assert_int_eq(subsfm_proj_stream_init(buf->ptr, need, n, cap, o), SUBSFM_OK);
    return buf->ptr;
}

START_TEST(stream_matches_batch)
{
    static scene s;
    static solved b;
    static double P[MAXM * 12], X[4 * MAXN], lam[MAXM * MAXN];
    subsfm_proj_info info;
    tu_buffer buf;
    void *st;
    int i, k = -1;
    make_scene(&s, 20, 15, 0, 1.0, 101);
    st = new_stream(&buf, 15, 20, NULL);
    ck_assert_int_eq(subsfm_proj_stream_frames(&k, st), SUBSFM_OK);
    ck_assert_int_eq(k, 0);
    info.struct_size = sizeof info;
    for (i = 0; i < 20; ++i) {
        ck_assert_int_eq(subsfm_proj_stream_add_frame(st, s.u + i * 15 * 2, 15), SUBSFM_OK);
        if (i == 0) {
            ck_assert_int_eq(subsfm_proj_stream_result(P, X, lam, &info, st), SUBSFM_ERR_STREAM_TOO_SHORT);
            ck_assert_int_eq(subsfm_proj_stream_history(NULL, NULL, st), SUBSFM_ERR_STREAM_TOO_SHORT);
        }
        else
            ck_assert_int_eq(subsfm_proj_stream_result(P, X, lam, &info, st), SUBSFM_OK);
    }
    ck_assert_int_eq(subsfm_proj_stream_frames(&k, st), SUBSFM_OK);
    ck_assert_int_eq(k, 20);
    {
        double prox[20], shat[20];
        ck_assert_int_eq(subsfm_proj_stream_history(prox, shat, st), SUBSFM_OK);
        ck_assert_double_eq(prox[18], info.proximity);
        ck_assert_double_eq(shat[18], info.sigma_hat);
        ck_assert_double_gt(prox[0], 0.0);
    }
    solve(&b, s.u, 20, 15, NULL);
    ck_assert_int_eq(b.st, SUBSFM_OK);
    /* the recursive form ends within a few percent of the batch form */
    ck_assert_double_lt(fabs(info.sigma_hat / b.info.sigma_hat - 1.0), 0.05);
    ck_assert_double_lt(info.proximity, 2.0 * b.info.proximity);
    /* full: the 21st frame is refused and the state stays usable */
    ck_assert_int_eq(subsfm_proj_stream_add_frame(st, s.u, 15), SUBSFM_ERR_STREAM_FULL);
    ck_assert_int_eq(subsfm_proj_stream_result(NULL, NULL, NULL, &info, st), SUBSFM_OK);
    tu_free(&buf);
}
END_TEST

START_TEST(stream_noise_free_with_iterations)
{
    static scene s;
    static double P[MAXM * 12], X[4 * MAXN], lam[MAXM * MAXN];
    double worst = 0.0;
    int j, r, c;
    subsfm_proj_stream_options o;
    subsfm_proj_info info;
    tu_buffer buf;
    void *st;
    int i;
    make_scene(&s, 12, 15, 1, 0.0, 111);
    subsfm_proj_stream_options_init(&o);
    o.iterations_per_frame = 60;
    o.window = 4; /* frames 0..7 leave the window: their result depths are re-estimated */
    st = new_stream(&buf, 15, 12, &o);
    for (i = 0; i < 12; ++i) ck_assert_int_eq(subsfm_proj_stream_add_frame(st, s.u + i * 15 * 2, 15), SUBSFM_OK);
    info.struct_size = sizeof info;
    ck_assert_int_eq(subsfm_proj_stream_result(P, X, lam, &info, st), SUBSFM_OK);
    ck_assert_double_lt(info.sigma_hat, 1e-8);
    ck_assert_int_eq(info.iterations, 60);
    /* depths[i][j] (u_ij, 1) = P_i X_j for every frame, inside the window or not */
    for (i = 0; i < 12; ++i)
        for (j = 0; j < 15; ++j)
            for (r = 0; r < 3; ++r) {
                double px = 0.0, lhs = (r < 2 ? s.u[(i * 15 + j) * 2 + r] : 1.0) * lam[i * 15 + j];
                for (c = 0; c < 4; ++c) px += P[i * 12 + r * 4 + c] * X[c * 15 + j];
                worst = fmax(worst, fabs(px - lhs));
            }
    ck_assert_double_lt(worst, 1e-8);
    tu_free(&buf);
}
END_TEST

START_TEST(stream_has_no_jump_when_frames_leave_the_window)
{
    /* Regression: frames that leave the window kept their balanced scale and
     * skewed every point's depth gauge, so sigma-hat jumped (0.85 px at 0.3 px
     * noise) when the first frame left a window of 5. */
    static scene s;
    subsfm_proj_stream_options o;
    tu_buffer buf;
    void *st;
    double shat[30];
    int i;
    make_scene(&s, 20, 15, 0, 0.3, 3);
    subsfm_proj_stream_options_init(&o);
    o.window = 5;
    st = new_stream(&buf, 15, 20, &o);
    for (i = 0; i < 20; ++i) ck_assert_int_eq(subsfm_proj_stream_add_frame(st, s.u + i * 15 * 2, 15), SUBSFM_OK);
    ck_assert_int_eq(subsfm_proj_stream_history(NULL, shat, st), SUBSFM_OK);
    for (i = 4; i < 19; ++i) ck_assert_double_lt(shat[i], 0.45); /* 6 frames and more */
    tu_free(&buf);
}
END_TEST

START_TEST(stream_rejects_bad_frames_and_states)
{
    static scene s;
    static double frame[MAXN * 2], P1[MAXM * 12], P2[MAXM * 12], X1[4 * MAXN], X2[4 * MAXN];
    static double L1[MAXM * MAXN], L2[MAXM * MAXN];
    static unsigned char saved[1 << 16];
    subsfm_proj_stream_options o;
    subsfm_proj_info info;
    tu_buffer buf, other;
    size_t need = 0;
    void *st;
    int i, k;
    make_scene(&s, 6, 12, 0, 0.5, 121);
    ck_assert_int_eq(subsfm_proj_stream_state_size(NULL, 12, 6), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_proj_stream_state_size(&need, 5, 6), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_proj_stream_state_size(&need, 12, 1), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_proj_stream_state_size(&need, 12, 6), SUBSFM_OK);
    ck_assert_uint_le(need, sizeof saved);
    other = tu_alloc(need + 8, 0);
    ck_assert_int_eq(subsfm_proj_stream_init(NULL, need, 12, 6, NULL), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_proj_stream_init(other.ptr, need - 1, 12, 6, NULL), SUBSFM_ERR_WORKSPACE_TOO_SMALL);
    ck_assert_int_eq(subsfm_proj_stream_init((unsigned char *)other.ptr + 8, need, 12, 6, NULL),
                     SUBSFM_ERR_WORKSPACE_MISALIGNED);
    subsfm_proj_stream_options_init(&o);
    o.window = 0;
    ck_assert_int_eq(subsfm_proj_stream_init(other.ptr, need, 12, 6, &o), SUBSFM_ERR_BAD_OPTION);
    o.window = 3;
    o.struct_size = 2;
    ck_assert_int_eq(subsfm_proj_stream_init(other.ptr, need, 12, 6, &o), SUBSFM_ERR_BAD_STRUCT_SIZE);
    ck_assert_int_eq(subsfm_proj_stream_init(other.ptr, need, 4, 6, NULL), SUBSFM_ERR_BAD_SIZE);
    /* a buffer never initialised, or overwritten, is a bad state */
    memset(other.ptr, 0, need);
    ck_assert_int_eq(subsfm_proj_stream_frames(&k, other.ptr), SUBSFM_ERR_BAD_STATE);
    ck_assert_int_eq(subsfm_proj_stream_add_frame(other.ptr, s.u, 12), SUBSFM_ERR_BAD_STATE);
    ck_assert_int_eq(subsfm_proj_stream_result(NULL, NULL, NULL, NULL, other.ptr), SUBSFM_ERR_BAD_STATE);
    ck_assert_int_eq(subsfm_proj_stream_history(NULL, NULL, other.ptr), SUBSFM_ERR_BAD_STATE);
    ck_assert_int_eq(subsfm_proj_stream_history(NULL, NULL, NULL), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_proj_stream_frames(NULL, other.ptr), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_proj_stream_frames(&k, NULL), SUBSFM_ERR_NULL_POINTER);

    st = new_stream(&buf, 12, 6, NULL);
    for (i = 0; i < 3; ++i) ck_assert_int_eq(subsfm_proj_stream_add_frame(st, s.u + i * 24, 12), SUBSFM_OK);
    memcpy(saved, st, need);
    info.struct_size = sizeof info;
    ck_assert_int_eq(subsfm_proj_stream_result(P1, X1, L1, &info, st), SUBSFM_OK);
    /* bad frames: each refused, every byte of the state (scratch and free
     * slots included) identical afterwards */
    ck_assert_int_eq(subsfm_proj_stream_add_frame(st, NULL, 12), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(memcmp(saved, st, need), 0);
    ck_assert_int_eq(subsfm_proj_stream_add_frame(st, s.u + 3 * 24, 11), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(memcmp(saved, st, need), 0);
    memcpy(frame, s.u + 3 * 24, sizeof(double) * 24);
    frame[5] = NAN;
    ck_assert_int_eq(subsfm_proj_stream_add_frame(st, frame, 12), SUBSFM_ERR_NONFINITE);
    ck_assert_int_eq(memcmp(saved, st, need), 0);
    for (k = 0; k < 12; ++k) { frame[2 * k] = 3.0 * k; frame[2 * k + 1] = 2.0 * frame[2 * k] - 1.0; }
    ck_assert_int_eq(subsfm_proj_stream_add_frame(st, frame, 12), SUBSFM_ERR_DEGENERATE);
    ck_assert_int_eq(memcmp(saved, st, need), 0);
    ck_assert_int_eq(subsfm_proj_stream_result(P2, X2, L2, &info, st), SUBSFM_OK);
    ck_assert_int_eq(memcmp(P1, P2, sizeof(double) * 3 * 12), 0);
    ck_assert_int_eq(memcmp(X1, X2, sizeof(double) * 4 * 12), 0);
    ck_assert_int_eq(memcmp(L1, L2, sizeof(double) * 3 * 12), 0);
    ck_assert_int_eq(subsfm_proj_stream_frames(&k, st), SUBSFM_OK);
    ck_assert_int_eq(k, 3);
    /* still works: add the next frame */
    ck_assert_int_eq(subsfm_proj_stream_add_frame(st, s.u + 3 * 24, 12), SUBSFM_OK);
    info.struct_size = 1;
    ck_assert_int_eq(subsfm_proj_stream_result(NULL, NULL, NULL, &info, st), SUBSFM_ERR_BAD_STRUCT_SIZE);
    /* corrupt the header: frame count beyond capacity, or any other field */
    memcpy(saved, st, need);
    ((unsigned char *)st)[20] ^= 0x40;
    ck_assert_int_eq(subsfm_proj_stream_frames(&k, st), SUBSFM_ERR_BAD_STATE);
    memcpy(st, saved, need);
    ck_assert_int_eq(subsfm_proj_stream_frames(&k, st), SUBSFM_OK);
    /* a copy of the state is a valid stream (no pointers inside) */
    memcpy(other.ptr, st, need);
    ck_assert_int_eq(subsfm_proj_stream_frames(&k, other.ptr), SUBSFM_OK);
    ck_assert_int_eq(k, 4);
    /* duplicate tracks across every frame held */
    {
        tu_buffer b2;
        void *s2 = new_stream(&b2, 12, 6, NULL);
        memcpy(frame, s.u, sizeof(double) * 24);
        frame[2] = frame[0];
        frame[3] = frame[1];
        memcpy(saved, s2, need);
        ck_assert_int_eq(subsfm_proj_stream_add_frame(s2, frame, 12), SUBSFM_ERR_DUPLICATE_POINTS);
        ck_assert_int_eq(memcmp(saved, s2, need), 0);
        ck_assert_int_eq(subsfm_proj_stream_add_frame(s2, s.u, 12), SUBSFM_OK);
        memcpy(saved, s2, need);
        ck_assert_int_eq(subsfm_proj_stream_add_frame(s2, s.u, 12), SUBSFM_ERR_NO_MOTION);
        ck_assert_int_eq(memcmp(saved, s2, need), 0);
        tu_free(&b2);
        /* a failure deep in the recursion, after the reconstruction wrote its
         * scratch: a second image that is an affine map of the first gives
         * rank(T) < 4 */
        s2 = new_stream(&b2, 12, 6, NULL);
        ck_assert_int_eq(subsfm_proj_stream_add_frame(s2, s.u, 12), SUBSFM_OK);
        for (k = 0; k < 24; ++k) frame[k] = 2.0 * s.u[k] + 1.0;
        memcpy(saved, s2, need);
        ck_assert_int_eq(subsfm_proj_stream_add_frame(s2, frame, 12), SUBSFM_ERR_DEGENERATE);
        ck_assert_int_eq(memcmp(saved, s2, need), 0);
        tu_free(&b2);
    }
    tu_free(&buf);
    tu_free(&other);
}
END_TEST

START_TEST(stream_allocates_nothing)
{
    static scene s;
    tu_buffer buf;
    void *st;
    int i;
    long count = 0;
    subsfm_status worst = SUBSFM_OK;
    make_scene(&s, 8, 15, 0, 0.5, 131);
    st = new_stream(&buf, 15, 8, NULL);
    ck_assert_int_eq(subsfm_proj_stream_add_frame(st, s.u, 15), SUBSFM_OK);
    ck_assert_int_eq(subsfm_proj_stream_add_frame(st, s.u + 30, 15), SUBSFM_OK); /* warm-up */
#ifndef SUBSFM_ASAN
    ac_reset();
#endif
    for (i = 2; i < 8; ++i) {
        subsfm_status r = subsfm_proj_stream_add_frame(st, s.u + i * 30, 15);
        if (r != SUBSFM_OK) worst = r;
    }
#ifndef SUBSFM_ASAN
    count = ac_count();
#endif
    ck_assert_int_eq(worst, SUBSFM_OK);
    ck_assert_int_eq(count, 0);
    tu_free(&buf);
}
END_TEST

/* Anderson acceleration (the default) and the plain iteration reach the same
 * fixed point: the output depths are in the balanced gauge, so they compare
 * directly, and so do X's row space and sigma-hat; noise-free the accelerated
 * run needs fewer iterations in both set-ups. */
START_TEST(accelerated_and_plain_reach_the_same_reconstruction)
{
    static scene s;
    static solved a, p;
    subsfm_proj_options o;
    int slow, k;
    const double noise[2] = { 0.0, 1.0 };
    subsfm_proj_options_init(&o);
    ck_assert_int_eq(o.acceleration, SUBSFM_PROJ_ACCEL_DEFAULT);
    ck_assert_int_gt(o.acceleration, 0);
    for (slow = 0; slow < 2; ++slow)
        for (k = 0; k < 2; ++k) {
            make_scene(&s, 10, 15, slow, noise[k], 901 + 10 * slow + k);
            solve(&a, s.u, s.m, s.n, NULL);
            o.acceleration = 0;
            solve(&p, s.u, s.m, s.n, &o);
            ck_assert_int_eq(a.st, SUBSFM_OK);
            ck_assert_int_eq(p.st, SUBSFM_OK);
            ck_assert_double_lt(subspace_distance(a.X, p.X, s.n), 1e-7);
            ck_assert_double_lt(tu_max_abs_diff(a.depths, p.depths, (size_t)s.m * s.n), 1e-7);
            if (k == 0) {
                ck_assert_double_lt(a.info.sigma_hat, 1e-8);
                ck_assert_int_lt(a.info.iterations, p.info.iterations);
            } else {
                ck_assert_double_eq_tol(a.info.sigma_hat, p.info.sigma_hat, 1e-8 * p.info.sigma_hat);
            }
            ck_assert_double_eq(a.hist[a.info.iterations - 1], a.info.proximity);
        }
}
END_TEST

/* The acceleration option: its range, the older options layout (without the
 * field) gets the default, other sizes are refused, the relative depths
 * (no fixed point) ignore it, and the workspace grows with its depth. */
START_TEST(acceleration_option_and_layouts)
{
    static scene s;
    static solved d, v1, r0, r1;
    subsfm_proj_options o;
    size_t plain = 0, accel = 0, deep = 0;
    make_scene(&s, 8, 15, 0, 0.5, 911);
    subsfm_proj_options_init(&o);
    o.acceleration = -1;
    ck_assert_int_eq(subsfm_proj_workspace_size(&plain, 8, 15, &o), SUBSFM_ERR_BAD_OPTION);
    o.acceleration = SUBSFM_PROJ_ACCEL_MAX_DEPTH + 1;
    ck_assert_int_eq(subsfm_proj_workspace_size(&plain, 8, 15, &o), SUBSFM_ERR_BAD_OPTION);
    o.acceleration = 0;
    ck_assert_int_eq(subsfm_proj_workspace_size(&plain, 8, 15, &o), SUBSFM_OK);
    o.acceleration = SUBSFM_PROJ_ACCEL_DEFAULT;
    ck_assert_int_eq(subsfm_proj_workspace_size(&accel, 8, 15, &o), SUBSFM_OK);
    o.acceleration = SUBSFM_PROJ_ACCEL_MAX_DEPTH;
    ck_assert_int_eq(subsfm_proj_workspace_size(&deep, 8, 15, &o), SUBSFM_OK);
    ck_assert_uint_lt(plain, accel);
    ck_assert_uint_lt(accel, deep);
    /* version 1 of the struct ended before `acceleration` */
    solve(&d, s.u, s.m, s.n, NULL);
    subsfm_proj_options_init(&o);
    o.acceleration = 0; /* past the caller's struct: must not be read */
    o.struct_size = offsetof(subsfm_proj_options, acceleration);
    solve(&v1, s.u, s.m, s.n, &o);
    ck_assert_int_eq(v1.st, d.st);
    ck_assert_int_eq(v1.info.iterations, d.info.iterations);
    ck_assert_double_eq(v1.info.sigma_hat, d.info.sigma_hat);
    o.struct_size = offsetof(subsfm_proj_options, acceleration) + 1;
    ck_assert_int_eq(subsfm_proj_workspace_size(&plain, 8, 15, &o), SUBSFM_ERR_BAD_STRUCT_SIZE);
    o.struct_size = sizeof o + 8;
    ck_assert_int_eq(subsfm_proj_workspace_size(&plain, 8, 15, &o), SUBSFM_ERR_BAD_STRUCT_SIZE);
    /* relative depths: the plain iteration whatever the option */
    subsfm_proj_options_init(&o);
    o.depths = SUBSFM_PROJ_DEPTHS_RELATIVE;
    o.max_iterations = 30;
    solve(&r1, s.u, s.m, s.n, &o);
    o.acceleration = 0;
    solve(&r0, s.u, s.m, s.n, &o);
    ck_assert_int_eq(r1.info.iterations, r0.info.iterations);
    ck_assert_double_eq(r1.info.sigma_hat, r0.info.sigma_hat);
    ck_assert_double_eq(tu_max_abs_diff(r1.depths, r0.depths, (size_t)s.m * s.n), 0.0);
}
END_TEST

static Suite *projective_suite(void)
{
    Suite *s = suite_create("projective");
    TCase *tc = tcase_create("projective");
    tcase_set_timeout(tc, 120);
    tcase_add_test(tc, noise_free_sigma_hat_below_1e8);
    tcase_add_test(tc, cameras_and_depths_reproduce_the_images);
    tcase_add_test(tc, noisy_sigma_hat_close_to_sigma);
    tcase_add_test(tc, invariant_to_affine_image_changes_and_point_order);
    tcase_add_test(tc, dual_form_equals_primal);
    tcase_add_test(tc, block_iteration_solve_equals_dual);
    tcase_add_test(tc, accelerated_and_plain_reach_the_same_reconstruction);
    tcase_add_test(tc, acceleration_option_and_layouts);
    tcase_add_test(tc, kinetic_and_relative_depths);
    tcase_add_test(tc, not_converged_is_reported);
    tcase_add_test(tc, degenerate_scenes);
    tcase_add_test(tc, bad_inputs_get_their_statuses);
    tcase_add_test(tc, solve_leaves_inputs_and_outside_buffer_alone);
    tcase_add_test(tc, scene_generator_follows_the_setup);
    tcase_add_test(tc, eval_helpers_statuses);
    tcase_add_test(tc, stream_matches_batch);
    tcase_add_test(tc, stream_noise_free_with_iterations);
    tcase_add_test(tc, stream_has_no_jump_when_frames_leave_the_window);
    tcase_add_test(tc, stream_rejects_bad_frames_and_states);
    tcase_add_test(tc, stream_allocates_nothing);
    suite_add_tcase(s, tc);
    return s;
}

int main(void) { return tu_run_suite(projective_suite()); }
