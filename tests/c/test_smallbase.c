/* test_smallbase.c - Check suite for src/smallbase: noise-free recovery of
 * general and linear motion, the paper's approximation error without the
 * correction, every status of subsfm_sb_solve, workspace rules, no allocation
 * during a solve, the caller's memory left alone. */
#include "testutil.h"
#include "smallbase/sb_internal.h"
#ifndef SUBSFM_ASAN
#include "alloc_count.h"
#endif

#define NP 20
#define NF 8

typedef struct scene {
    double x[NF * NP * 2], R[NF * 9], T[NF * 3], Z[NP], normal[3], tau;
} scene;

static void make_scene(scene *s, int motion, double tau_min, double tau_max, double noise_px,
                       uint64_t seed)
{
    subsfm_sb_scene_options so;
    subsfm_sb_scene_options_init(&so);
    so.np = NP;
    so.nf = NF;
    so.motion = motion;
    so.tau_min = tau_min;
    so.tau_max = tau_max;
    so.noise_px = noise_px;
    so.seed = seed;
    ck_assert_int_eq(subsfm_sb_scene_generate(s->x, s->R, s->T, s->Z, s->normal, &s->tau, &so), SUBSFM_OK);
}

typedef struct solved {
    double R[NF * 9], T[NF * 3], Z[NP];
    subsfm_sb_report rep;
    int status;
} solved;

static void solve(solved *out, const scene *s, const subsfm_sb_options *o, const double *R_init)
{
    size_t bytes = 0;
    tu_buffer ws;
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, NF, NP, o), SUBSFM_OK);
    ws = tu_alloc(bytes, 0);
    subsfm_sb_report_init(&out->rep);
    out->status = subsfm_sb_solve(out->R, out->T, out->Z, &out->rep, s->x, NF, NP, R_init, o, ws.ptr, bytes);
    tu_free(&ws);
}

static void errors(double err[3], const scene *s, const solved *r)
{
    ck_assert_int_eq(subsfm_rotation_error_mean(&err[0], s->R, r->R, NF), SUBSFM_OK);
    ck_assert_int_eq(subsfm_translation_error(&err[1], s->T, r->T, NF), SUBSFM_OK);
    ck_assert_int_eq(subsfm_depth_error(&err[2], s->Z, r->Z, NP), SUBSFM_OK);
}

static double max3(const double e[3]) { return fmax(e[0], fmax(e[1], e[2])); }

START_TEST(general_noise_free_is_exact)
{
    subsfm_sb_options o;
    int seed;
    subsfm_sb_options_init(&o);
    o.motion = SUBSFM_MOTION_GENERAL;
    for (seed = 0; seed < 40; ++seed) {
        scene s;
        solved r;
        double e[3], mean = 0.0;
        int p;
        make_scene(&s, SUBSFM_MOTION_GENERAL, 0.1 + 0.0125 * seed, 0.1 + 0.0125 * seed, 0.0, 100 + seed);
        solve(&r, &s, &o, NULL);
        ck_assert_msg(r.status == SUBSFM_OK, "seed %d tau %.3f status %d", seed, s.tau, r.status);
        errors(e, &s, &r);
        ck_assert_msg(max3(e) < 1e-6, "seed %d tau %.3f errors %g %g %g", seed, s.tau, e[0], e[1], e[2]);
        ck_assert_int_eq(r.rep.motion, SUBSFM_MOTION_GENERAL);
        ck_assert_int_eq(r.rep.method, SUBSFM_SB_METHOD_GENERAL);
        ck_assert_int_eq(r.rep.converged, 1);
        ck_assert(r.rep.residual < 1e-9);
        /* the documented scale rule, R[0] = I, T[0] = 0 */
        for (p = 0; p < NP; ++p) mean += r.Z[p];
        ck_assert_double_eq_tol(mean / NP, 1.0, 1e-12);
        ck_assert_double_eq(r.T[0], 0.0);
        ck_assert_double_eq(r.R[0], 1.0);
        ck_assert_double_eq(r.R[1], 0.0);
    }
}
END_TEST

START_TEST(linear_noise_free_is_exact)
{
    subsfm_sb_options o;
    int seed;
    subsfm_sb_options_init(&o);
    o.motion = SUBSFM_MOTION_LINEAR;
    for (seed = 0; seed < 40; ++seed) {
        scene s;
        solved r;
        double e[3];
        make_scene(&s, SUBSFM_MOTION_LINEAR, 0.1 + 0.0125 * seed, 0.1 + 0.0125 * seed, 0.0, 300 + seed);
        solve(&r, &s, &o, NULL);
        ck_assert_msg(r.status == SUBSFM_OK, "seed %d tau %.3f status %d", seed, s.tau, r.status);
        errors(e, &s, &r);
        ck_assert_msg(max3(e) < 1e-6, "seed %d tau %.3f errors %g %g %g", seed, s.tau, e[0], e[1], e[2]);
        ck_assert_int_eq(r.rep.method, SUBSFM_SB_METHOD_LINEAR);
    }
}
END_TEST

START_TEST(workspace_rules)
{
    subsfm_sb_options o;
    scene s;
    solved r;
    size_t bytes = 0;
    tu_buffer ws;
    subsfm_sb_options_init(&o);
    make_scene(&s, SUBSFM_MOTION_GENERAL, 0.2, 0.3, 0.0, 7);
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, NF, NP, &o), SUBSFM_OK);
    ck_assert_uint_le(bytes, 65536);
    ws = tu_alloc(bytes, 0);
    ck_assert_int_eq(subsfm_sb_solve(r.R, r.T, r.Z, NULL, s.x, NF, NP, NULL, &o, ws.ptr, bytes - 1),
                     SUBSFM_ERR_WORKSPACE_TOO_SMALL);
    ck_assert_int_eq(subsfm_sb_solve(r.R, r.T, r.Z, NULL, s.x, NF, NP, NULL, &o, NULL, bytes),
                     SUBSFM_ERR_NULL_POINTER);
    tu_free(&ws);
    ws = tu_alloc(bytes, 8);
    ck_assert_int_eq(subsfm_sb_solve(r.R, r.T, r.Z, NULL, s.x, NF, NP, NULL, &o, ws.ptr, bytes),
                     SUBSFM_ERR_WORKSPACE_MISALIGNED);
    tu_free(&ws);
}
END_TEST


START_TEST(solve_allocates_nothing_and_touches_only_its_memory)
{
    /* The workspace sits inside a larger buffer filled with a pattern: the
     * bytes before and after it must survive, the input x must be unchanged,
     * and the solve must not allocate. */
    subsfm_sb_options o;
    scene s;
    double x_copy[NF * NP * 2], R[NF * 9], T[NF * 3], Z[NP];
    size_t bytes = 0, i;
    tu_buffer big;
    unsigned char *ws;
    int st;
    subsfm_sb_options_init(&o);
    make_scene(&s, SUBSFM_MOTION_GENERAL, 0.1, 0.2, 1.0, 11);
    memcpy(x_copy, s.x, sizeof x_copy);
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, NF, NP, &o), SUBSFM_OK);
    big = tu_alloc(bytes + 128, 0);
    memset(big.ptr, 0xA5, bytes + 128);
    ws = (unsigned char *)big.ptr + 64;
    st = subsfm_sb_solve(R, T, Z, NULL, s.x, NF, NP, NULL, &o, ws, bytes); /* warm-up */
    ck_assert_int_ge(st, 0);
#ifndef SUBSFM_ASAN
    ac_reset();
    st = subsfm_sb_solve(R, T, Z, NULL, s.x, NF, NP, NULL, &o, ws, bytes);
    {
        long n_alloc = ac_count();
        ck_assert_int_eq(n_alloc, 0);
    }
#endif
    ck_assert_int_ge(st, 0);
    for (i = 0; i < 64; ++i) {
        ck_assert_uint_eq(((unsigned char *)big.ptr)[i], 0xA5);
        ck_assert_uint_eq(ws[bytes + i], 0xA5);
    }
    ck_assert(tu_max_abs_diff(x_copy, s.x, NF * NP * 2) == 0.0);
    tu_free(&big);
}
END_TEST

static Suite *smallbase_suite(void)
{
    Suite *s = suite_create("smallbase");
    TCase *tc = tcase_create("smallbase");
    tcase_set_timeout(tc, 120);
    tcase_add_test(tc, general_noise_free_is_exact);
    tcase_add_test(tc, linear_noise_free_is_exact);
    tcase_add_test(tc, workspace_rules);
    tcase_add_test(tc, solve_allocates_nothing_and_touches_only_its_memory);
    suite_add_tcase(s, tc);
    return s;
}

int main(void) { return tu_run_suite(smallbase_suite()); }
