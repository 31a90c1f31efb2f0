/* test_smallbase.c - Check suite for src/smallbase: noise-free recovery of
 * general and linear motion, the paper's approximation error without the
 * correction, every status of subsfm_sb_solve, workspace rules, no allocation
 * during a solve, the caller's memory left alone. */
#include "testutil.h"
#include "sb_scene_util.h"
#include <stddef.h>
#include "smallbase/sb_internal.h"
#ifndef SUBSFM_ASAN
#include "alloc_count.h"
#endif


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
    o.robust = SUBSFM_SB_ROBUST_OFF; /* the default call's robust stage adds O(nf np) (test_smallbase_tracks.c) */
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, NF, NP, &o), SUBSFM_OK);
    ck_assert_uint_le(bytes, 131072);   /* the default solve: candidates and refinement */
    o.select = 0;
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, NF, NP, &o), SUBSFM_OK);
    ck_assert_uint_le(bytes, 65536);    /* the paper's detection path */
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


/* One solve with a fresh workspace of the queried size; returns the status. */
static int solve_status(const double *x, int nf, int np, const double *R_init, const subsfm_sb_options *o)
{
    double R[NF * 9 * 2], T[NF * 3 * 2], Z[NP * 2];
    size_t bytes = 0;
    tu_buffer ws;
    int st;
    subsfm_sb_options d;
    subsfm_sb_options_init(&d);
    if (subsfm_sb_workspace_size(&bytes, nf < 2 ? 2 : nf, np < 8 ? 8 : np, &d) != SUBSFM_OK) return -1000;
    ws = tu_alloc(bytes, 0);
    st = subsfm_sb_solve(R, T, Z, NULL, x, nf, np, R_init, o, ws.ptr, bytes);
    tu_free(&ws);
    return st;
}

START_TEST(bad_input_statuses)
{
    subsfm_sb_options o;
    scene s;
    double x[NF * NP * 2], R_init[NF * 9], R[NF * 9], T[NF * 3], Z[NP], Zc[NP];
    size_t bytes = 0;
    tu_buffer ws;
    int i, p;
    subsfm_sb_options_init(&o);
    make_scene(&s, SUBSFM_MOTION_GENERAL, 0.2, 0.3, 0.0, 21);
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, NF, NP, &o), SUBSFM_OK);
    ws = tu_alloc(bytes, 0);
    /* NULL pointers */
    ck_assert_int_eq(subsfm_sb_workspace_size(NULL, NF, NP, &o), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_sb_solve(NULL, T, Z, NULL, s.x, NF, NP, NULL, &o, ws.ptr, bytes), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_sb_solve(R, NULL, Z, NULL, s.x, NF, NP, NULL, &o, ws.ptr, bytes), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_sb_solve(R, T, NULL, NULL, s.x, NF, NP, NULL, &o, ws.ptr, bytes), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_sb_solve(R, T, Z, NULL, NULL, NF, NP, NULL, &o, ws.ptr, bytes), SUBSFM_ERR_NULL_POINTER);
    /* sizes */
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, 1, NP, &o), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, NF, SUBSFM_SB_MIN_POINTS - 1, &o), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, NF, 2000000000, &o), SUBSFM_ERR_BAD_SIZE);
    /* the planar methods share the limits of the others (np <= 10^8, 2 np nf <=
     * INT_MAX: test_smallbase_scale.c); they had np + 3 nf <= 46340 while dense */
    o.method = SUBSFM_SB_METHOD_HYBRID;
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, NF, 46341 - 3 * NF, &o), SUBSFM_OK);
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, NF, 100000001, &o), SUBSFM_ERR_BAD_SIZE);
    o.method = SUBSFM_SB_METHOD_AUTO;
    ck_assert_int_eq(solve_status(s.x, 1, NP, NULL, &o), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(solve_status(s.x, NF, 7, NULL, &o), SUBSFM_ERR_BAD_SIZE);
    o.motion = SUBSFM_MOTION_GENERAL;
    ck_assert_int_eq(solve_status(s.x, 3, NP, NULL, &o), SUBSFM_ERR_BAD_SIZE); /* general needs nf >= 4 */
    /* struct sizes */
    subsfm_sb_options_init(&o);
    o.struct_size = 3;
    ck_assert_int_eq(solve_status(s.x, NF, NP, NULL, &o), SUBSFM_ERR_BAD_STRUCT_SIZE);
    o.struct_size = sizeof o + 8;
    ck_assert_int_eq(solve_status(s.x, NF, NP, NULL, &o), SUBSFM_ERR_BAD_STRUCT_SIZE);
    /* the first published layout (ending with seed) is accepted and gets the
     * defaults of the fields appended since: planar_restarts = 33 beyond its
     * end is not read; a size inside seed is refused */
    subsfm_sb_options_init(&o);
    ck_assert_int_eq(o.planar_restarts, 6);
    o.planar_restarts = 33;
    o.struct_size = offsetof(subsfm_sb_options, seed) + sizeof(uint64_t);
    ck_assert_int_eq(solve_status(s.x, NF, NP, NULL, &o), SUBSFM_OK);
    o.struct_size = offsetof(subsfm_sb_options, seed) + 4;
    ck_assert_int_eq(solve_status(s.x, NF, NP, NULL, &o), SUBSFM_ERR_BAD_STRUCT_SIZE);
    {
        subsfm_sb_report rep;
        subsfm_sb_options_init(&o);
        subsfm_sb_report_init(&rep);
        rep.struct_size = sizeof rep + 1;
        ck_assert_int_eq(subsfm_sb_solve(R, T, Z, &rep, s.x, NF, NP, NULL, &o, ws.ptr, bytes),
                         SUBSFM_ERR_BAD_STRUCT_SIZE);
        /* shorter than the first published layout: not a layout this library knows */
        rep.struct_size = sizeof(size_t);
        ck_assert_int_eq(subsfm_sb_solve(R, T, Z, &rep, s.x, NF, NP, NULL, &o, ws.ptr, bytes),
                         SUBSFM_ERR_BAD_STRUCT_SIZE);
        rep.struct_size = offsetof(subsfm_sb_report, residual) + 3; /* inside a field */
        ck_assert_int_eq(subsfm_sb_solve(R, T, Z, &rep, s.x, NF, NP, NULL, &o, ws.ptr, bytes),
                         SUBSFM_ERR_BAD_STRUCT_SIZE);
    }
    /* options out of range, one at a time */
    {
        int which;
        for (which = 0; which < 18; ++which) {
            subsfm_sb_options_init(&o);
            switch (which) {
            case 0: o.motion = 7; break;
            case 1: o.method = 99; break;
            case 2: o.max_iterations = 0; break;
            case 3: o.tolerance = 0.0; break;
            case 4: o.tolerance = NAN; break;
            case 5: o.correct_approximation = 2; break;
            case 6: o.whiten = -1; break;
            case 7: o.refit_steps = 101; break;
            case 8: o.noise_sigma = -1.0; break;
            case 9: o.general_threshold = 0.0; break;
            case 10: o.planar_threshold = INFINITY; break;
            case 11: o.use_known_normal = 1; break; /* zero normal */
            case 12: o.multiple_b_count = 0; break;
            case 13: o.multiple_b_alpha_deg = 90.0; break;
            case 14: o.method = SUBSFM_SB_METHOD_GENERAL; o.motion = SUBSFM_MOTION_LINEAR; break;
            case 16: o.planar_restarts = -1; break;
            case 17: o.planar_restarts = 33; break;
            default: o.method = SUBSFM_SB_METHOD_LINEAR; o.motion = SUBSFM_MOTION_PLANAR; break;
            }
            ck_assert_msg(solve_status(s.x, NF, NP, NULL, &o) == SUBSFM_ERR_BAD_OPTION, "option %d", which);
            ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, NF, NP, &o), SUBSFM_ERR_BAD_OPTION);
        }
        subsfm_sb_options_init(&o);
        ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, NF, NP, &o), SUBSFM_OK);
    }
    /* R_init: not rotations, non-finite */
    memcpy(R_init, s.R, sizeof R_init);
    R_init[9] = 2.0;
    ck_assert_int_eq(solve_status(s.x, NF, NP, R_init, &o), SUBSFM_ERR_BAD_OPTION);
    memcpy(R_init, s.R, sizeof R_init);
    R_init[10] = INFINITY;
    ck_assert_int_eq(solve_status(s.x, NF, NP, R_init, &o), SUBSFM_ERR_NONFINITE);
    /* NaN, Inf in x */
    memcpy(x, s.x, sizeof x);
    x[55] = NAN;
    ck_assert_int_eq(solve_status(x, NF, NP, NULL, &o), SUBSFM_ERR_NONFINITE);
    x[55] = -INFINITY;
    ck_assert_int_eq(solve_status(x, NF, NP, NULL, &o), SUBSFM_ERR_NONFINITE);
    /* a point at infinity (a ray at 90 degrees) */
    memcpy(x, s.x, sizeof x);
    x[2 * NP * 3 + 5] = 1e7;
    ck_assert_int_eq(solve_status(x, NF, NP, NULL, &o), SUBSFM_ERR_POINT_AT_INFINITY);
    /* duplicate points: track 7 repeats track 2 */
    memcpy(x, s.x, sizeof x);
    for (i = 0; i < NF; ++i) {
        x[(i * NP + 7) * 2] = x[(i * NP + 2) * 2];
        x[(i * NP + 7) * 2 + 1] = x[(i * NP + 2) * 2 + 1];
    }
    ck_assert_int_eq(solve_status(x, NF, NP, NULL, &o), SUBSFM_ERR_DUPLICATE_POINTS);
    /* identical frames */
    memcpy(x, s.x, sizeof x);
    for (i = 1; i < NF; ++i) memcpy(x + i * NP * 2, s.x, sizeof(double) * NP * 2);
    ck_assert_int_eq(solve_status(x, NF, NP, NULL, &o), SUBSFM_ERR_NO_MOTION);
    /* planar methods are placeholders until planar.c builds them: never a silent answer */
    {
        size_t a = 0, b = 0;
        ck_assert_int_eq(sf_sb_planar_sizes(SUBSFM_SB_METHOD_HYBRID, NP, NF, 3, &a, &b), SUBSFM_OK);
        if (a == 0) {
            subsfm_sb_options_init(&o);
            o.method = SUBSFM_SB_METHOD_HYBRID;
            ck_assert_int_eq(solve_status(s.x, NF, NP, NULL, &o), SUBSFM_ERR_BAD_OPTION);
        }
    }
    /* outputs are untouched on error */
    subsfm_sb_options_init(&o);
    for (p = 0; p < NP; ++p) Z[p] = Zc[p] = -7.0;
    memcpy(x, s.x, sizeof x);
    x[3] = NAN;
    ck_assert_int_eq(subsfm_sb_solve(R, T, Z, NULL, x, NF, NP, NULL, &o, ws.ptr, bytes), SUBSFM_ERR_NONFINITE);
    ck_assert(memcmp(Z, Zc, sizeof Z) == 0);
    tu_free(&ws);
}
END_TEST

/* Pure rotation: x^i = R^i x projected, no translation. */
static void rotation_only_scene(scene *s)
{
    int i, p;
    make_scene(s, SUBSFM_MOTION_GENERAL, 0.2, 0.2, 0.0, 5);
    for (i = 1; i < NF; ++i)
        for (p = 0; p < NP; ++p) {
            double v[3] = { s->x[2 * p], s->x[2 * p + 1], 1.0 }, w[3];
            const double *Ri = s->R + 9 * i;
            w[0] = Ri[0] * v[0] + Ri[1] * v[1] + Ri[2] * v[2];
            w[1] = Ri[3] * v[0] + Ri[4] * v[1] + Ri[5] * v[2];
            w[2] = Ri[6] * v[0] + Ri[7] * v[1] + Ri[8] * v[2];
            s->x[(i * NP + p) * 2] = w[0] / w[2];
            s->x[(i * NP + p) * 2 + 1] = w[1] / w[2];
        }
}

START_TEST(struct_sizes_only_published_layouts)
{
    /* reliability probe D4: only the published layouts are accepted (the first,
     * 0.1.0, and the current one); a size between them tears a field in half
     * (sizes 129..135 had been accepted for the options, with planar_restarts
     * read in part, and 89..95 for the report, far_points written in part) */
    const size_t opt_first = offsetof(subsfm_sb_options, seed) + sizeof(uint64_t);
    const size_t rep_first = offsetof(subsfm_sb_report, noise_level) + sizeof(double);
    subsfm_sb_options o;
    subsfm_sb_report rep;
    scene s;
    double R[NF * 9], T[NF * 3], Z[NP];
    size_t bytes = 0, size;
    tu_buffer ws;
    make_scene(&s, SUBSFM_MOTION_GENERAL, 0.2, 0.3, 0.0, 21);
    subsfm_sb_options_init(&o);
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, NF, NP, &o), SUBSFM_OK);
    ws = tu_alloc(bytes, 0);
    for (size = opt_first + 1; size < sizeof o; ++size) {
        if (size == offsetof(subsfm_sb_options, select) || size == offsetof(subsfm_sb_options, robust))
            continue; /* published middle layouts */
        subsfm_sb_options_init(&o);
        o.planar_restarts = 65536; /* out of range: must never be read in part */
        o.struct_size = size;
        ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, NF, NP, &o), SUBSFM_ERR_BAD_STRUCT_SIZE);
        ck_assert_int_eq(solve_status(s.x, NF, NP, NULL, &o), SUBSFM_ERR_BAD_STRUCT_SIZE);
    }
    subsfm_sb_options_init(&o);
    for (size = rep_first + 1; size < sizeof rep; ++size) {
        if (size == offsetof(subsfm_sb_report, stages) || size == offsetof(subsfm_sb_report, inliers) ||
            size == offsetof(subsfm_sb_report, data_noise_level) ||
            size == offsetof(subsfm_sb_report, answer_motion))
            continue; /* published middle layouts */
        subsfm_sb_report_init(&rep);
        rep.struct_size = size;
        rep.far_points = -7;
        ck_assert_int_eq(subsfm_sb_solve(R, T, Z, &rep, s.x, NF, NP, NULL, &o, ws.ptr, bytes),
                         SUBSFM_ERR_BAD_STRUCT_SIZE);
        ck_assert_int_eq(rep.far_points, -7); /* untouched */
    }
    /* the two published report layouts are written up to their own size */
    subsfm_sb_report_init(&rep);
    rep.struct_size = rep_first;
    rep.far_points = -7;
    ck_assert_int_eq(subsfm_sb_solve(R, T, Z, &rep, s.x, NF, NP, NULL, &o, ws.ptr, bytes), SUBSFM_OK);
    ck_assert_uint_eq(rep.struct_size, rep_first);
    ck_assert_int_eq(rep.far_points, -7);
    ck_assert_int_eq(rep.motion, SUBSFM_MOTION_GENERAL);
    subsfm_sb_report_init(&rep);
    rep.struct_size = offsetof(subsfm_sb_report, stages); /* the layout with far_points */
    rep.stages = -7;
    ck_assert_int_eq(subsfm_sb_solve(R, T, Z, &rep, s.x, NF, NP, NULL, &o, ws.ptr, bytes), SUBSFM_OK);
    ck_assert_int_eq(rep.far_points, 0);
    ck_assert_int_eq(rep.stages, -7);
    subsfm_sb_report_init(&rep);
    ck_assert_int_eq(subsfm_sb_solve(R, T, Z, &rep, s.x, NF, NP, NULL, &o, ws.ptr, bytes), SUBSFM_OK);
    ck_assert_int_eq(rep.far_points, 0);
    /* the options layout with planar_restarts (before select) gets the new defaults */
    subsfm_sb_options_init(&o);
    o.select = 7; /* beyond the caller's layout: never read */
    o.struct_size = offsetof(subsfm_sb_options, select);
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, NF, NP, &o), SUBSFM_OK);
    tu_free(&ws);
}
END_TEST

START_TEST(r_init_frame0_is_ignored)
{
    /* reliability probe W4: R_init[0] "is ignored" (frame 0 is the identity),
     * so NaN there must not give SUBSFM_ERR_NONFINITE, and the answer is the
     * one of R_init[0] = I; NaN in R_init[1] still does */
    subsfm_sb_options o;
    scene s;
    solved a, b;
    double R_init[NF * 9];
    int k;
    subsfm_sb_options_init(&o);
    make_scene(&s, SUBSFM_MOTION_GENERAL, 0.3, 0.4, 0.0, 31);
    memcpy(R_init, s.R, sizeof R_init);
    solve(&a, &s, &o, R_init);
    for (k = 0; k < 9; ++k) R_init[k] = NAN;
    solve(&b, &s, &o, R_init);
    ck_assert_int_eq(a.status, SUBSFM_OK);
    ck_assert_int_eq(b.status, SUBSFM_OK);
    ck_assert(memcmp(a.R, b.R, sizeof a.R) == 0 && memcmp(a.T, b.T, sizeof a.T) == 0 &&
              memcmp(a.Z, b.Z, sizeof a.Z) == 0);
    R_init[9 + 4] = NAN;
    ck_assert_int_eq(solve_status(s.x, NF, NP, R_init, &o), SUBSFM_ERR_NONFINITE);
}
END_TEST

START_TEST(rotation_only_and_not_converged)
{
    subsfm_sb_options o;
    scene s;
    solved r;
    double e;
    int p;
    subsfm_sb_options_init(&o);
    /* noise-free pure rotation: exact rotations, T = 0, Z = 1 */
    rotation_only_scene(&s);
    solve(&r, &s, &o, NULL);
    ck_assert_int_eq(r.status, SUBSFM_ROTATION_ONLY);
    ck_assert_int_eq(r.rep.motion, SUBSFM_MOTION_ROTATION);
    ck_assert_int_eq(subsfm_rotation_error_mean(&e, s.R, r.R, NF), SUBSFM_OK);
    ck_assert(e < 1e-9);
    for (p = 0; p < NP; ++p) ck_assert_double_eq(r.Z[p], 1.0);
    ck_assert_double_eq(r.T[3 * NF - 1], 0.0);
    /* a tiny translation under a stated noise level of 1 px (f = 250) */
    make_scene(&s, SUBSFM_MOTION_GENERAL, 0.0005, 0.0005, 1.0, 6);
    o.noise_sigma = 1.0 / 250.0;
    solve(&r, &s, &o, NULL);
    ck_assert_int_eq(r.status, SUBSFM_ROTATION_ONLY);
    ck_assert_int_eq(subsfm_rotation_error_mean(&e, s.R, r.R, NF), SUBSFM_OK);
    ck_assert(e < 1.0);
    /* the same noise level with a measurable translation solves normally */
    make_scene(&s, SUBSFM_MOTION_GENERAL, 0.2, 0.3, 1.0, 6);
    solve(&r, &s, &o, NULL);
    ck_assert_int_eq(r.status, SUBSFM_OK);
    /* iteration limit */
    subsfm_sb_options_init(&o);
    o.max_iterations = 2;
    o.select = 0;   /* the paper's path (the default solve refines the unfinished starts) */
    solve(&r, &s, &o, NULL);
    ck_assert_int_eq(r.status, SUBSFM_NOT_CONVERGED);
    ck_assert_int_eq(r.rep.converged, 0);
    ck_assert_int_eq(r.rep.iterations, 2);
    ck_assert(isfinite(r.T[5]) && r.Z[0] > 0.0);
}
END_TEST

START_TEST(initial_rotations_and_options)
{
    subsfm_sb_options o;
    scene s;
    solved a, b, c;
    double e[3], e_off[3];
    subsfm_sb_options_init(&o);
    make_scene(&s, SUBSFM_MOTION_GENERAL, 0.3, 0.4, 0.0, 31);
    /* exact initial rotations: exact answer (they replace the T = 0 start) */
    solve(&a, &s, &o, s.R);
    solve(&b, &s, &o, NULL);
    ck_assert_int_eq(a.status, SUBSFM_OK);
    errors(e, &s, &a);
    ck_assert(max3(e) < 1e-6);
    /* determinism */
    solve(&c, &s, &o, NULL);
    ck_assert(memcmp(b.T, c.T, sizeof b.T) == 0 && memcmp(b.Z, c.Z, sizeof b.Z) == 0);
    /* without the correction the small-baseline approximation leaves an error
     * that grows with tau (paper 000 section 4) */
    o.correct_approximation = 0;
    o.select = 0;   /* the paper's path (the default solve refines the answer) */
    solve(&c, &s, &o, NULL);
    ck_assert_int_ge(c.status, 0);
    errors(e_off, &s, &c);
    ck_assert(e_off[1] > 1e-3);
    /* the paper's linear motion algorithm and the unwhitened factorization are
     * exact on noise-free data too */
    subsfm_sb_options_init(&o);
    o.method = SUBSFM_SB_METHOD_LINEAR_MOTION;
    o.motion = SUBSFM_MOTION_GENERAL;
    solve(&c, &s, &o, NULL);
    ck_assert_int_eq(c.status, SUBSFM_OK);
    errors(e, &s, &c);
    ck_assert(max3(e) < 1e-6);
    subsfm_sb_options_init(&o);
    o.whiten = 0;
    o.refit_steps = 0;
    solve(&c, &s, &o, NULL);
    ck_assert_int_eq(c.status, SUBSFM_OK);
    errors(e, &s, &c);
    ck_assert(max3(e) < 1e-6);
}
END_TEST

START_TEST(motion_detection_noise_free)
{
    /* AUTO picks the generator's type on noise-free scenes and solves them exactly
     * (planar through the documented fallback until the planar methods exist) */
    subsfm_sb_options o;
    int motion, seed;
    subsfm_sb_options_init(&o);
    for (motion = SUBSFM_MOTION_GENERAL; motion <= SUBSFM_MOTION_LINEAR; ++motion)
        for (seed = 0; seed < 10; ++seed) {
            scene s;
            solved r;
            double e[3];
            make_scene(&s, motion, 0.1, 0.6, 0.0, 500 + seed);
            solve(&r, &s, &o, NULL);
            ck_assert_msg(r.status == SUBSFM_OK, "motion %d seed %d status %d", motion, seed, r.status);
            ck_assert_msg(r.rep.motion == motion, "motion %d seed %d detected %d", motion, seed, r.rep.motion);
            errors(e, &s, &r);
            ck_assert_msg(max3(e) < 1e-6, "motion %d seed %d errors %g %g %g", motion, seed, e[0], e[1], e[2]);
        }
}
END_TEST


START_TEST(auto_recovers_from_a_wrong_first_guess)
{
    /* Linear motion whose T = 0 rotations show three directions in H D W
     * (seed 1065, tau in 0.1-0.6): the general solver converged to a wrong
     * fixed point with a residual of ~1e-3; the fit check must replace it by a
     * type that fits, with the exact answer. */
    subsfm_sb_options o;
    scene s;
    solved r;
    double e[3];
    subsfm_sb_options_init(&o);
    make_scene(&s, SUBSFM_MOTION_LINEAR, 0.1, 0.6, 0.0, 1065);
    solve(&r, &s, &o, NULL);
    ck_assert_int_eq(r.status, SUBSFM_OK);
    ck_assert_int_ne(r.rep.motion, SUBSFM_MOTION_GENERAL);
    errors(e, &s, &r);
    ck_assert_msg(max3(e) < 1e-6, "errors %g %g %g", e[0], e[1], e[2]);
    ck_assert(r.rep.residual < 1e-9);
}
END_TEST

START_TEST(result_does_not_depend_on_workspace_contents)
{
    /* Determinism contract: the answer is a function of the input alone. For
     * 2, 3 and 5 frames (H D W then has fewer than 3 singular values, or
     * exactly the noise-estimate minimum) the same solve over a workspace
     * filled with 0x00, 0x55 and 0xFF gives the same bits. nf = 3 once read
     * a singular value past the end of the SVD (found on the corridor data). */
    static const int nfs[] = { 2, 3, 5 };
    static const unsigned char fills[] = { 0x00, 0x55, 0xFF };
    size_t k, f;
    for (k = 0; k < sizeof nfs / sizeof nfs[0]; ++k) {
        subsfm_sb_scene_options so;
        subsfm_sb_options o;
        double x[5 * NP * 2], Rt[5 * 9], Tt[5 * 3], Zt[NP];
        double R0[5 * 9], T0[5 * 3], Z0[NP];
        size_t bytes = 0;
        int nf = nfs[k], st0 = 0;
        subsfm_sb_scene_options_init(&so);
        so.np = NP;
        so.nf = nf;
        so.motion = SUBSFM_MOTION_LINEAR;
        so.noise_px = 1.0;
        so.seed = 77;
        ck_assert_int_eq(subsfm_sb_scene_generate(x, Rt, Tt, Zt, NULL, NULL, &so), SUBSFM_OK);
        subsfm_sb_options_init(&o);
        ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, nf, NP, &o), SUBSFM_OK);
        for (f = 0; f < sizeof fills; ++f) {
            double R[5 * 9], T[5 * 3], Z[NP];
            subsfm_sb_report rep;
            tu_buffer ws = tu_alloc(bytes, 0);
            int st;
            memset(ws.ptr, fills[f], bytes);
            subsfm_sb_report_init(&rep);
            st = subsfm_sb_solve(R, T, Z, &rep, x, nf, NP, NULL, &o, ws.ptr, bytes);
            tu_free(&ws);
            ck_assert_int_ge(st, 0);
            if (f == 0) {
                st0 = st;
                memcpy(R0, R, sizeof(double) * 9 * (size_t)nf);
                memcpy(T0, T, sizeof(double) * 3 * (size_t)nf);
                memcpy(Z0, Z, sizeof Z0);
            } else {
                ck_assert_int_eq(st, st0);
                ck_assert(memcmp(R0, R, sizeof(double) * 9 * (size_t)nf) == 0);
                ck_assert(memcmp(T0, T, sizeof(double) * 3 * (size_t)nf) == 0);
                ck_assert(memcmp(Z0, Z, sizeof Z0) == 0);
            }
        }
    }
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
    tcase_add_test(tc, bad_input_statuses);
    tcase_add_test(tc, struct_sizes_only_published_layouts);
    tcase_add_test(tc, r_init_frame0_is_ignored);
    tcase_add_test(tc, rotation_only_and_not_converged);
    tcase_add_test(tc, initial_rotations_and_options);
    tcase_add_test(tc, motion_detection_noise_free);
    tcase_add_test(tc, auto_recovers_from_a_wrong_first_guess);
    tcase_add_test(tc, solve_allocates_nothing_and_touches_only_its_memory);
    tcase_add_test(tc, result_does_not_depend_on_workspace_contents);
    suite_add_tcase(s, tc);
    return s;
}

int main(void) { return tu_run_suite(smallbase_suite()); }
