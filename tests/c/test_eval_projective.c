/* test_eval_projective.c - subsfm_proj_sigma_hat(): sigma-hat (41) of any
 * cameras and points is the figure the projective solvers report for their
 * own, with and without a mask; unobserved entries are never read; statuses. */
#include "testutil.h"

#define M 8
#define N 30
#define SENTINEL (-12345.0)

typedef struct scene { double u[M * N * 2], P[M * 12], X[4 * N]; unsigned char vis[M * N]; } scene;

/* Section 5.1 at 1 px; the mask drops about 30% of the entries, keeps
 * images 0..2 full enough, and leaves track 0 seen in one image only. */
static void scene_draw(scene *s, unsigned seed)
{
    subsfm_proj_scene_options o;
    int k;
    subsfm_proj_scene_options_init(&o);
    o.n = N;
    o.m = M;
    o.noise_px = 1.0;
    o.seed = seed;
    ck_assert_int_eq(subsfm_proj_scene_generate(s->u, s->P, s->X, &o), SUBSFM_OK);
    srand(seed);
    for (k = 0; k < M * N; ++k) s->vis[k] = k < 3 * N || rand() % 10 >= 3;
    for (k = 0; k < M; ++k) s->vis[k * N] = k == 4;
}

static double solve(double *P, double *X, const scene *s, int masked)
{
    subsfm_proj_info info;
    tu_buffer w;
    size_t need;
    subsfm_proj_info_init(&info);
    if (masked) {
        ck_assert_int_eq(subsfm_proj_visible_workspace_size(&need, M, N, NULL), SUBSFM_OK);
        w = tu_alloc(need, 0);
        ck_assert_int_ge(subsfm_proj_solve_visible(P, X, NULL, NULL, &info, s->u, s->vis, M, N, NULL,
                                                   w.ptr, need), 0);
    } else {
        ck_assert_int_eq(subsfm_proj_workspace_size(&need, M, N, NULL), SUBSFM_OK);
        w = tu_alloc(need, 0);
        ck_assert_int_ge(subsfm_proj_solve(P, X, NULL, NULL, &info, s->u, M, N, NULL, w.ptr, need), 0);
    }
    tu_free(&w);
    return info.sigma_hat;
}

START_TEST(sigma_hat_is_the_solvers_figure)
{
    static scene s;
    double P[M * 12], X[4 * N], P0[M * 12], reported, sh = SENTINEL;
    int masked;
    scene_draw(&s, 7);
    for (masked = 0; masked <= 1; ++masked) {
        reported = solve(P, X, &s, masked);
        ck_assert(reported > 0.3 && reported < 3.0);
        memcpy(P0, P, sizeof P);
        ck_assert_int_eq(subsfm_proj_sigma_hat(&sh, s.u, masked ? s.vis : NULL, P, X, M, N), SUBSFM_OK);
        ck_assert(tu_max_abs_diff(P, P0, M * 12) == 0.0); /* inputs are not written */
        ck_assert(fabs(sh - reported) <= 1e-12 * reported);
    }
}
END_TEST

/* An all-ones mask is no mask; unobserved entries (NaN) are never read, nor
 * are the entries of a track seen in one image (not counted: X column 0). */
START_TEST(sigma_hat_reads_only_counted_observations)
{
    static scene s;
    unsigned char ones[M * N];
    double P[M * 12], X[4 * N], a = SENTINEL, b = SENTINEL;
    int k;
    scene_draw(&s, 8);
    solve(P, X, &s, 0);
    memset(ones, 1, sizeof ones);
    ck_assert_int_eq(subsfm_proj_sigma_hat(&a, s.u, NULL, P, X, M, N), SUBSFM_OK);
    ck_assert_int_eq(subsfm_proj_sigma_hat(&b, s.u, ones, P, X, M, N), SUBSFM_OK);
    ck_assert(a == b);
    solve(P, X, &s, 1);
    ck_assert_int_eq(subsfm_proj_sigma_hat(&a, s.u, s.vis, P, X, M, N), SUBSFM_OK);
    for (k = 0; k < M * N; ++k)
        if (!s.vis[k] || k % N == 0) s.u[2 * k] = s.u[2 * k + 1] = NAN;
    ck_assert_int_eq(subsfm_proj_sigma_hat(&b, s.u, s.vis, P, X, M, N), SUBSFM_OK);
    ck_assert(a == b);
}
END_TEST

START_TEST(sigma_hat_statuses)
{
    static scene s;
    double P[M * 12], X[4 * N], sh = SENTINEL;
    unsigned char vis[M * N];
    scene_draw(&s, 9);
    memcpy(P, s.P, sizeof P);
    memcpy(X, s.X, sizeof X);
    ck_assert_int_eq(subsfm_proj_sigma_hat(NULL, s.u, NULL, P, X, M, N), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_proj_sigma_hat(&sh, NULL, NULL, P, X, M, N), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_proj_sigma_hat(&sh, s.u, NULL, NULL, X, M, N), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_proj_sigma_hat(&sh, s.u, NULL, P, NULL, M, N), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_proj_sigma_hat(&sh, s.u, NULL, P, X, 1, N), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_proj_sigma_hat(&sh, s.u, NULL, P, X, M, 0), SUBSFM_ERR_BAD_SIZE);
    /* d = 2mn - 3n - 11m + 15 <= 0: 2 images of 7 points (d = 0) */
    ck_assert_int_eq(subsfm_proj_sigma_hat(&sh, s.u, NULL, P, X, 2, 7), SUBSFM_ERR_BAD_SIZE);
    memset(vis, 1, sizeof vis);
    vis[5] = 2;
    ck_assert_int_eq(subsfm_proj_sigma_hat(&sh, s.u, vis, P, X, M, N), SUBSFM_ERR_BAD_OPTION);
    vis[5] = 1;
    X[3] = NAN;
    ck_assert_int_eq(subsfm_proj_sigma_hat(&sh, s.u, vis, P, X, M, N), SUBSFM_ERR_NONFINITE);
    X[3] = s.X[3];
    s.u[2 * N + 1] = INFINITY; /* image 1, point 0: observed */
    ck_assert_int_eq(subsfm_proj_sigma_hat(&sh, s.u, vis, P, X, M, N), SUBSFM_ERR_NONFINITE);
    s.u[2 * N + 1] = 0.0;
    {
        int i, r;
        for (r = 0; r < 4; ++r) X[(size_t)r * N + 2] = 0.0; /* point 2 has no image */
        ck_assert_int_eq(subsfm_proj_sigma_hat(&sh, s.u, vis, P, X, M, N), SUBSFM_ERR_POINT_AT_INFINITY);
        for (i = 1; i < M; ++i) vis[(size_t)i * N + 2] = 0; /* seen in image 0 only: not counted */
    }
    ck_assert(sh == SENTINEL);
    ck_assert_int_eq(subsfm_proj_sigma_hat(&sh, s.u, vis, P, X, M, N), SUBSFM_OK);
    ck_assert(sh > 0.0);
}
END_TEST

static Suite *eval_projective_suite(void)
{
    Suite *s = suite_create("eval_projective");
    TCase *tc = tcase_create("sigma_hat");
    tcase_add_test(tc, sigma_hat_is_the_solvers_figure);
    tcase_add_test(tc, sigma_hat_reads_only_counted_observations);
    tcase_add_test(tc, sigma_hat_statuses);
    suite_add_tcase(s, tc);
    return s;
}

int main(void) { return tu_run_suite(eval_projective_suite()); }
