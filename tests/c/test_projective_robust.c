/* test_projective_robust.c - the robust mode of subsfm_proj_solve(): outlier
 * tracks found and left out, the inliers' answer equal to the clean solve's,
 * deterministic from the seed, older option and info layouts accepted, bad
 * options refused. */
#include <check.h>
#include "testutil.h"
#include <math.h>
#include <stddef.h>
#include <string.h>

#define N 40
#define M 8

typedef struct rscene {
    double u[M * N * 2], clean[M * (N) * 2];
    unsigned char bad[N];
    int n_bad;
} rscene;

/* Section 5.1 at 1 px; every 5th track moved 5-50 px in every image. */
static void make_rscene(rscene *s, uint64_t seed)
{
    subsfm_proj_scene_options o;
    int i, j, c = 0;
    subsfm_proj_scene_options_init(&o);
    o.n = N;
    o.m = M;
    o.noise_px = 1.0;
    o.seed = seed;
    ck_assert_int_eq(subsfm_proj_scene_generate(s->u, NULL, NULL, &o), SUBSFM_OK);
    s->n_bad = 0;
    for (j = 0; j < N; ++j) {
        s->bad[j] = j % 5 == 2;
        s->n_bad += s->bad[j];
    }
    for (i = 0; i < M; ++i)
        for (j = 0, c = 0; j < N; ++j) {
            double *p = s->u + (i * N + j) * 2;
            if (!s->bad[j]) {
                s->clean[(i * (N - 8) + c) * 2] = p[0];
                s->clean[(i * (N - 8) + c) * 2 + 1] = p[1];
                ++c;
                continue;
            }
            p[0] += (5.0 + 45.0 * fabs(sin(3.1 * i + j))) * cos(1.7 * i * j + 0.3);
            p[1] += (5.0 + 45.0 * fabs(sin(3.1 * i + j))) * sin(1.7 * i * j + 0.3);
        }
}

static subsfm_status solve_with(subsfm_proj_info *info, double *P, double *X, const double *u, int n,
                                const subsfm_proj_options *o)
{
    size_t need = 0;
    tu_buffer w;
    subsfm_status st;
    ck_assert_int_eq(subsfm_proj_workspace_size(&need, M, n, o), SUBSFM_OK);
    w = tu_alloc(need, 0);
    st = subsfm_proj_solve(P, X, NULL, NULL, info, u, M, n, o, w.ptr, need);
    tu_free(&w);
    return st;
}

START_TEST(robust_mode_finds_the_outlier_tracks)
{
    static rscene s;
    static double P[M * 12], X[4 * N], P2[M * 12], X2[4 * N];
    static unsigned char mask[N], mask2[N];
    subsfm_proj_options o;
    subsfm_proj_info info, clean, again;
    int j;
    make_rscene(&s, 3);
    ck_assert_int_eq(s.n_bad, 8);
    subsfm_proj_options_init(&o);
    clean.struct_size = sizeof clean;
    ck_assert_int_eq(solve_with(&clean, NULL, NULL, s.clean, N - 8, &o), SUBSFM_OK);
    /* the plain solve is ruined by the outliers */
    info.struct_size = sizeof info;
    ck_assert_int_eq(solve_with(&info, NULL, NULL, s.u, N, &o), SUBSFM_OK);
    ck_assert_double_gt(info.sigma_hat, 3.0 * clean.sigma_hat);
    ck_assert_int_eq(info.inliers, N);
    o.robust = 1;
    o.robust_seed = 11;
    o.inlier_mask = mask;
    ck_assert_int_eq(solve_with(&info, P, X, s.u, N, &o), SUBSFM_OK);
    for (j = 0; j < N; ++j) ck_assert_int_eq(mask[j], !s.bad[j]);
    ck_assert_int_eq(info.inliers, N - 8);
    /* the inliers' solve is the clean solve */
    ck_assert_double_eq_tol(info.sigma_hat, clean.sigma_hat, 1e-9 * clean.sigma_hat);
    for (j = 0; j < 4 * N; ++j) ck_assert(isfinite(X[j]));
    /* deterministic from the seed: the same bits again */
    o.inlier_mask = mask2;
    again.struct_size = sizeof again;
    ck_assert_int_eq(solve_with(&again, P2, X2, s.u, N, &o), SUBSFM_OK);
    ck_assert_double_eq(tu_max_abs_diff(P, P2, M * 12), 0.0);
    ck_assert_int_eq(memcmp(X, X2, sizeof X), 0);
    ck_assert_int_eq(memcmp(mask, mask2, sizeof mask), 0);
    /* without robust mode the mask is all ones */
    o.robust = 0;
    ck_assert_int_eq(solve_with(&info, NULL, NULL, s.u, N, &o), SUBSFM_OK);
    for (j = 0; j < N; ++j) ck_assert_int_eq(mask2[j], 1);
}
END_TEST

START_TEST(robust_mode_on_clean_tracks_keeps_every_track)
{
    static rscene s;
    subsfm_proj_options o;
    subsfm_proj_info info, plain;
    subsfm_proj_scene_options so;
    subsfm_proj_scene_options_init(&so);
    so.n = N;
    so.m = M;
    so.noise_px = 1.0;
    so.seed = 9;
    ck_assert_int_eq(subsfm_proj_scene_generate(s.u, NULL, NULL, &so), SUBSFM_OK);
    subsfm_proj_options_init(&o);
    plain.struct_size = sizeof plain;
    ck_assert_int_eq(solve_with(&plain, NULL, NULL, s.u, N, &o), SUBSFM_OK);
    o.robust = 1;
    info.struct_size = sizeof info;
    ck_assert_int_eq(solve_with(&info, NULL, NULL, s.u, N, &o), SUBSFM_OK);
    ck_assert_int_eq(info.inliers, N);
    ck_assert_double_eq_tol(info.sigma_hat, plain.sigma_hat, 1e-9 * plain.sigma_hat);
}
END_TEST

/* The paper's 15 tracks in 10 images, 3 of them moved 5-50 px in every
 * image: with so few tracks an inlier left out of a solve has a residual of
 * 3-11 sigma-hat under cameras fitted without it (the earlier version left
 * 1.4-2.9% of the inliers out); the re-admission stage judges it like the
 * inliers. Every seed: the mask exact, sigma-hat the clean solve's. */
START_TEST(robust_mode_keeps_every_inlier_of_fifteen)
{
    enum { n = 15, m = 10, nb = 3 };
    static double u[m * n * 2], clean[m * (n - nb) * 2], P[m * 12];
    static unsigned char mask[n];
    subsfm_proj_scene_options so;
    subsfm_proj_options o;
    subsfm_proj_info info, ref;
    size_t need = 0;
    tu_buffer w;
    uint64_t seed;
    int i, j;
    for (seed = 1; seed <= 12; ++seed) {
        subsfm_proj_scene_options_init(&so);
        so.n = n;
        so.m = m;
        so.noise_px = 1.0;
        so.seed = 40 + seed;
        ck_assert_int_eq(subsfm_proj_scene_generate(u, NULL, NULL, &so), SUBSFM_OK);
        for (i = 0; i < m; ++i)
            for (j = 0; j < n; ++j) {
                double *p = u + (i * n + j) * 2, len = 5.0 + 45.0 * fabs(sin(3.1 * i + j + (double)seed));
                if (j % 5 != 1) {
                    int c = j - (j + 4) / 5; /* the inliers before j */
                    clean[(i * (n - nb) + c) * 2] = p[0];
                    clean[(i * (n - nb) + c) * 2 + 1] = p[1];
                    continue;
                }
                p[0] += len * cos(1.7 * i * j + 0.3 * (double)seed);
                p[1] += len * sin(1.7 * i * j + 0.3 * (double)seed);
            }
        subsfm_proj_options_init(&o);
        ck_assert_int_eq(subsfm_proj_workspace_size(&need, m, n - nb, &o), SUBSFM_OK);
        w = tu_alloc(need, 0);
        ref.struct_size = sizeof ref;
        ck_assert_int_eq(subsfm_proj_solve(NULL, NULL, NULL, NULL, &ref, clean, m, n - nb, &o, w.ptr, need), SUBSFM_OK);
        tu_free(&w);
        o.robust = 1;
        o.robust_seed = seed;
        o.inlier_mask = mask;
        ck_assert_int_eq(subsfm_proj_workspace_size(&need, m, n, &o), SUBSFM_OK);
        w = tu_alloc(need, 0);
        info.struct_size = sizeof info;
        ck_assert_int_eq(subsfm_proj_solve(P, NULL, NULL, NULL, &info, u, m, n, &o, w.ptr, need), SUBSFM_OK);
        tu_free(&w);
        for (j = 0; j < n; ++j)
            ck_assert_msg(mask[j] == (j % 5 != 1), "seed %d: track %d's flag %d", (int)seed, j, mask[j]);
        ck_assert_int_eq(info.inliers, n - nb);
        ck_assert_double_eq_tol(info.sigma_hat, ref.sigma_hat, 1e-9 * ref.sigma_hat);
    }
}
END_TEST

START_TEST(robust_options_and_older_layouts)
{
    static rscene s;
    subsfm_proj_options o;
    subsfm_proj_info info;
    size_t need = 0, v2 = offsetof(subsfm_proj_options, robust), i1 = offsetof(subsfm_proj_info, inliers);
    tu_buffer w;
    make_rscene(&s, 5);
    subsfm_proj_options_init(&o);
    ck_assert_int_eq(o.robust, 0);
    ck_assert_ptr_null(o.inlier_mask);
    o.robust = 2;
    ck_assert_int_eq(subsfm_proj_workspace_size(&need, M, N, &o), SUBSFM_ERR_BAD_OPTION);
    o.robust = 1;
    o.robust_threshold = 0.5;
    ck_assert_int_eq(subsfm_proj_workspace_size(&need, M, N, &o), SUBSFM_ERR_BAD_OPTION);
    o.robust_threshold = 3.0;
    o.robust_subsets = 0;
    ck_assert_int_eq(subsfm_proj_workspace_size(&need, M, N, &o), SUBSFM_ERR_BAD_OPTION);
    o.robust_subsets = SUBSFM_PROJ_ROBUST_MAX_SUBSETS + 1;
    ck_assert_int_eq(subsfm_proj_workspace_size(&need, M, N, &o), SUBSFM_ERR_BAD_OPTION);
    o.robust_subsets = 100;
    o.dual = 1;
    ck_assert_int_eq(subsfm_proj_workspace_size(&need, M, N, &o), SUBSFM_ERR_BAD_OPTION);
    /* the robust workspace is larger than the plain one */
    {
        size_t plain = 0;
        o.dual = 0;
        ck_assert_int_eq(subsfm_proj_workspace_size(&need, M, N, &o), SUBSFM_OK);
        o.robust = 0;
        ck_assert_int_eq(subsfm_proj_workspace_size(&plain, M, N, &o), SUBSFM_OK);
        ck_assert_uint_gt(need, plain);
    }
    /* the version-2 options (no robust fields) and the version-1 info */
    subsfm_proj_options_init(&o);
    o.struct_size = v2;
    ck_assert_int_eq(subsfm_proj_workspace_size(&need, M, N, &o), SUBSFM_OK);
    w = tu_alloc(need, 0);
    memset(&info, 0x77, sizeof info);
    info.struct_size = i1;
    ck_assert_int_eq(subsfm_proj_solve(NULL, NULL, NULL, NULL, &info, s.u, M, N, &o, w.ptr, need), SUBSFM_OK);
    ck_assert(info.sigma_hat > 0.0);
    {
        int untouched;
        memset(&untouched, 0x77, sizeof untouched);
        ck_assert_int_eq(info.inliers, untouched); /* the field past the caller's struct is not written */
    }
    info.struct_size = i1 + 1;
    ck_assert_int_eq(subsfm_proj_solve(NULL, NULL, NULL, NULL, &info, s.u, M, N, &o, w.ptr, need),
                     SUBSFM_ERR_BAD_STRUCT_SIZE);
    tu_free(&w);
}
END_TEST

int main(void)
{
    Suite *s = suite_create("projective_robust");
    TCase *tc = tcase_create("core");
    tcase_set_timeout(tc, 120);
    tcase_add_test(tc, robust_mode_finds_the_outlier_tracks);
    tcase_add_test(tc, robust_mode_on_clean_tracks_keeps_every_track);
    tcase_add_test(tc, robust_mode_keeps_every_inlier_of_fifteen);
    tcase_add_test(tc, robust_options_and_older_layouts);
    suite_add_tcase(s, tc);
    return tu_run_suite(s);
}
