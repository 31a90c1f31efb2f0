/* test_projective_visible.c - subsfm_proj_solve_visible(): incomplete tracks
 * recovered exactly noise-free, the complete mask reaching the complete
 * solver's answer, the track rule (seen in >= 2 images), unobserved entries
 * never read, every bad input a status. */
#include <check.h>
#include "testutil.h"
#include <math.h>
#include <stdint.h>
#include <string.h>

#define MAXN 60
#define MAXM 12

typedef struct vscene {
    int m, n;
    double u[MAXM * MAXN * 2], P[MAXM * 12], X[4 * MAXN];
    unsigned char vis[MAXM * MAXN];
} vscene;

typedef struct vsolved {
    double P[MAXM * 12], X[4 * MAXN], depths[MAXM * MAXN], hist[2000];
    subsfm_proj_info info;
    subsfm_status st;
} vsolved;

/* A section 5.1 scene with a fraction `missing` of the entries unobserved
 * (a fixed pseudo-random pattern; NaN written there), every track kept in >= 2
 * images and every image at >= 6 tracks by construction. */
static void make_vscene(vscene *s, int m, int n, double noise, double missing, uint64_t seed)
{
    subsfm_proj_scene_options o;
    uint64_t x = seed * 2654435761u + 1;
    int i, j;
    subsfm_proj_scene_options_init(&o);
    o.m = m;
    o.n = n;
    o.noise_px = noise;
    o.seed = seed;
    s->m = m;
    s->n = n;
    ck_assert_int_eq(subsfm_proj_scene_generate(s->u, s->P, s->X, &o), SUBSFM_OK);
    for (i = 0; i < m; ++i)
        for (j = 0; j < n; ++j) {
            x ^= x << 13, x ^= x >> 7, x ^= x << 17;
            /* images 0 and 1 see the even / odd tracks always: every track twice */
            s->vis[i * n + j] = (i == (j % 2)) || (i == 2 + (j % 3)) || (double)(x % 1000) / 1000.0 >= missing;
            if (!s->vis[i * n + j]) s->u[(i * n + j) * 2] = s->u[(i * n + j) * 2 + 1] = NAN;
        }
}

static void solve_visible(vsolved *r, const vscene *s, const subsfm_proj_options *o)
{
    size_t need = 0;
    tu_buffer w;
    ck_assert_int_eq(subsfm_proj_visible_workspace_size(&need, s->m, s->n, o), SUBSFM_OK);
    w = tu_alloc(need, 0);
    r->info.struct_size = sizeof r->info;
    r->st = subsfm_proj_solve_visible(r->P, r->X, r->depths, r->hist, &r->info, s->u, s->vis, s->m, s->n, o,
                                      w.ptr, need);
    tu_free(&w);
}

/* max over the observed entries of the re-projection error of P, X (pixels) */
static double max_reprojection(const vsolved *r, const vscene *s)
{
    double worst = 0.0;
    int i, j, c, k;
    for (i = 0; i < s->m; ++i)
        for (j = 0; j < s->n; ++j) {
            double x[3];
            if (!s->vis[i * s->n + j]) continue;
            for (c = 0; c < 3; ++c) {
                x[c] = 0.0;
                for (k = 0; k < 4; ++k) x[c] += r->P[i * 12 + c * 4 + k] * r->X[k * s->n + j];
            }
            x[0] = fabs(x[0] / x[2] - s->u[(i * s->n + j) * 2]);
            x[1] = fabs(x[1] / x[2] - s->u[(i * s->n + j) * 2 + 1]);
            if (x[0] > worst) worst = x[0];
            if (x[1] > worst) worst = x[1];
        }
    return worst;
}

START_TEST(noise_free_incomplete_tracks_recovered)
{
    static vscene s;
    static vsolved r;
    subsfm_proj_options o;
    double fractions[3] = { 0.0, 0.3, 0.5 };
    int t;
    subsfm_proj_options_init(&o);
    o.max_iterations = 2000;
    for (t = 0; t < 3; ++t) {
        make_vscene(&s, 10, 40, 0.0, fractions[t], 7 + t);
        solve_visible(&r, &s, &o);
        ck_assert_int_eq(r.st, SUBSFM_OK);
        ck_assert_double_lt(r.info.sigma_hat, 1e-7);
        ck_assert_double_lt(max_reprojection(&r, &s), 1e-6);
        ck_assert_double_lt(r.info.proximity, 1e-18);
    }
}
END_TEST

START_TEST(complete_mask_reaches_the_complete_solver)
{
    static vscene s;
    static vsolved r;
    static double P[MAXM * 12], X[4 * MAXN], hist[400];
    subsfm_proj_info info;
    subsfm_proj_options o;
    size_t need = 0;
    tu_buffer w;
    int k;
    make_vscene(&s, 10, 30, 1.0, 0.0, 21);
    for (k = 0; k < 10 * 30; ++k) ck_assert_int_eq(s.vis[k], 1);
    subsfm_proj_options_init(&o);
    o.max_iterations = 2000;
    solve_visible(&r, &s, &o);
    ck_assert_int_eq(r.st, SUBSFM_OK);
    subsfm_proj_options_init(&o);
    ck_assert_int_eq(subsfm_proj_workspace_size(&need, 10, 30, &o), SUBSFM_OK);
    w = tu_alloc(need, 0);
    info.struct_size = sizeof info;
    ck_assert_int_eq(subsfm_proj_solve(P, X, NULL, hist, &info, s.u, 10, 30, &o, w.ptr, need), SUBSFM_OK);
    tu_free(&w);
    /* the same fixed point: sigma-hat to the stopping tolerance's reach */
    ck_assert_double_eq_tol(r.info.sigma_hat, info.sigma_hat, 1e-6 * info.sigma_hat);
    ck_assert_double_lt(r.info.sigma_hat, 1.3);
}
END_TEST

START_TEST(noisy_incomplete_tracks_near_sigma)
{
    static vscene s;
    static vsolved r;
    subsfm_proj_options o;
    subsfm_proj_options_init(&o);
    o.max_iterations = 2000;
    make_vscene(&s, 12, 60, 1.0, 0.3, 31);
    solve_visible(&r, &s, &o);
    ck_assert_int_eq(r.st, SUBSFM_OK);
    ck_assert_double_gt(r.info.sigma_hat, 0.8);
    ck_assert_double_lt(r.info.sigma_hat, 1.3);
    /* depths: 0 exactly where unobserved, positive-sum images elsewhere */
    {
        int i, j;
        for (i = 0; i < s.m; ++i)
            for (j = 0; j < s.n; ++j)
                if (!s.vis[i * s.n + j]) ck_assert_double_eq(r.depths[i * s.n + j], 0.0);
                else ck_assert(isfinite(r.depths[i * s.n + j]));
    }
    ck_assert_double_eq(r.hist[r.info.iterations - 1] > 0.0, 1.0);
}
END_TEST

START_TEST(tracks_seen_once_are_left_out)
{
    static vscene s, t;
    static vsolved r, q;
    subsfm_proj_options o;
    int i, c, j = 5;
    subsfm_proj_options_init(&o);
    o.max_iterations = 2000;
    make_vscene(&s, 10, 40, 0.5, 0.2, 41);
    t = s;
    /* track 5 seen in image 3 only in t; its other entries garbage (not NaN) */
    for (i = 0; i < 10; ++i) {
        t.vis[i * 40 + j] = i == 3;
        if (i != 3) t.u[(i * 40 + j) * 2] = t.u[(i * 40 + j) * 2 + 1] = 1e300;
    }
    solve_visible(&q, &t, &o);
    ck_assert_int_eq(q.st, SUBSFM_OK);
    for (c = 0; c < 4; ++c) ck_assert_double_eq(q.X[c * 40 + j], 0.0);
    for (i = 0; i < 10; ++i) ck_assert_double_eq(q.depths[i * 40 + j], 0.0);
    /* the same as the scene without that track's other views: the garbage is never read */
    for (i = 0; i < 10; ++i) s.vis[i * 40 + j] = i == 3;
    solve_visible(&r, &s, &o);
    ck_assert_int_eq(r.st, SUBSFM_OK);
    ck_assert_double_eq(tu_max_abs_diff(r.P, q.P, 120), 0.0);
    ck_assert_double_eq(r.info.sigma_hat, q.info.sigma_hat);
}
END_TEST

START_TEST(visible_bad_inputs_get_their_statuses)
{
    static vscene s;
    static vsolved r;
    subsfm_proj_options o;
    subsfm_proj_info info;
    size_t need = 0, robust_bytes = 0;
    tu_buffer w;
    int j;
    make_vscene(&s, 6, 30, 0.5, 0.2, 51);
    ck_assert_int_eq(subsfm_proj_visible_workspace_size(NULL, 6, 30, NULL), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_proj_visible_workspace_size(&need, 1, 30, NULL), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_proj_visible_workspace_size(&need, 6, 5, NULL), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_proj_visible_workspace_size(&need, 46341, 46341, NULL), SUBSFM_ERR_BAD_SIZE);
    subsfm_proj_options_init(&o);
    o.depths = SUBSFM_PROJ_DEPTHS_KINETIC;
    ck_assert_int_eq(subsfm_proj_visible_workspace_size(&need, 6, 30, &o), SUBSFM_ERR_BAD_OPTION);
    subsfm_proj_options_init(&o);
    o.dual = 1;
    ck_assert_int_eq(subsfm_proj_visible_workspace_size(&need, 6, 30, &o), SUBSFM_ERR_BAD_OPTION);
    subsfm_proj_options_init(&o);
    o.struct_size = 8;
    ck_assert_int_eq(subsfm_proj_visible_workspace_size(&need, 6, 30, &o), SUBSFM_ERR_BAD_STRUCT_SIZE);
    ck_assert_int_eq(subsfm_proj_visible_workspace_size(&need, 6, 30, NULL), SUBSFM_OK);
    w = tu_alloc(need + 64, 0);
    info.struct_size = sizeof info;
    /* no robust mode with a mask: the flag is refused, not ignored */
    subsfm_proj_options_init(&o);
    o.robust = 1;
    ck_assert_int_eq(subsfm_proj_visible_workspace_size(&robust_bytes, 6, 30, &o), SUBSFM_ERR_BAD_OPTION);
    ck_assert_int_eq(subsfm_proj_solve_visible(r.P, NULL, NULL, NULL, &info, s.u, s.vis, 6, 30, &o, w.ptr, need),
                     SUBSFM_ERR_BAD_OPTION);
    ck_assert_int_eq(subsfm_proj_solve_visible(NULL, NULL, NULL, NULL, &info, NULL, s.vis, 6, 30, NULL, w.ptr, need),
                     SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_proj_solve_visible(NULL, NULL, NULL, NULL, &info, s.u, NULL, 6, 30, NULL, w.ptr, need),
                     SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_proj_solve_visible(NULL, NULL, NULL, NULL, NULL, s.u, s.vis, 6, 30, NULL, w.ptr, need),
                     SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_proj_solve_visible(NULL, NULL, NULL, NULL, &info, s.u, s.vis, 6, 30, NULL, w.ptr, need - 1),
                     SUBSFM_ERR_WORKSPACE_TOO_SMALL);
    ck_assert_int_eq(subsfm_proj_solve_visible(NULL, NULL, NULL, NULL, &info, s.u, s.vis, 6, 30, NULL,
                                               (unsigned char *)w.ptr + 8, need),
                     SUBSFM_ERR_WORKSPACE_MISALIGNED);
    info.struct_size = 3;
    ck_assert_int_eq(subsfm_proj_solve_visible(NULL, NULL, NULL, NULL, &info, s.u, s.vis, 6, 30, NULL, w.ptr, need),
                     SUBSFM_ERR_BAD_STRUCT_SIZE);
    info.struct_size = sizeof info;
    /* a mask entry other than 0 / 1 */
    s.vis[7] = 2;
    ck_assert_int_eq(subsfm_proj_solve_visible(r.P, NULL, NULL, NULL, &info, s.u, s.vis, 6, 30, NULL, w.ptr, need),
                     SUBSFM_ERR_BAD_OPTION);
    s.vis[7] = 1;
    /* a NaN where observed */
    {
        double keep = s.u[14];
        s.u[14] = NAN;
        ck_assert_int_eq(subsfm_proj_solve_visible(r.P, NULL, NULL, NULL, &info, s.u, s.vis, 6, 30, NULL, w.ptr, need),
                         SUBSFM_ERR_NONFINITE);
        s.u[14] = keep;
    }
    /* an image that sees fewer than 6 counted tracks */
    for (j = 5; j < 30; ++j) s.vis[5 * 30 + j] = 0;
    ck_assert_int_eq(subsfm_proj_solve_visible(r.P, NULL, NULL, NULL, &info, s.u, s.vis, 6, 30, NULL, w.ptr, need),
                     SUBSFM_ERR_DEGENERATE);
    /* outputs untouched on error */
    {
        static double P0[6 * 12];
        memset(P0, 0x5a, sizeof P0);
        memcpy(r.P, P0, sizeof P0);
        ck_assert_int_eq(subsfm_proj_solve_visible(r.P, NULL, NULL, NULL, &info, s.u, s.vis, 6, 30, NULL, w.ptr, need),
                         SUBSFM_ERR_DEGENERATE);
        ck_assert_int_eq(memcmp(r.P, P0, sizeof P0), 0);
    }
    tu_free(&w);
}
END_TEST

int main(void)
{
    Suite *s = suite_create("projective_visible");
    TCase *tc = tcase_create("core");
    tcase_set_timeout(tc, 120);
    tcase_add_test(tc, noise_free_incomplete_tracks_recovered);
    tcase_add_test(tc, complete_mask_reaches_the_complete_solver);
    tcase_add_test(tc, noisy_incomplete_tracks_near_sigma);
    tcase_add_test(tc, tracks_seen_once_are_left_out);
    tcase_add_test(tc, visible_bad_inputs_get_their_statuses);
    suite_add_tcase(s, tc);
    return tu_run_suite(s);
}
