/* test_workspace.c - the header's compile-time workspace bounds
 * (SUBSFM_*_WORKSPACE_MAX) against the size queries over a grid of sizes and
 * every method and option that changes a layout; and the 32-bit size_t
 * guards: sizes whose byte counts wrap a 32-bit size_t are SIZE_OVERFLOW there
 * and OK on 64 bits (make check-targets runs this suite on i386 and armhf). */
#include "testutil.h"

/* The bounds are constant expressions: a firmware build sizes static arrays. */
static unsigned char sb_static[SUBSFM_SB_WORKSPACE_MAX(8, 20)]
    __attribute__((aligned(SUBSFM_WORKSPACE_ALIGNMENT)));
static unsigned char proj_static[SUBSFM_PROJ_WORKSPACE_MAX(10, 50, SUBSFM_PROJ_ACCEL_DEFAULT)]
    __attribute__((aligned(SUBSFM_WORKSPACE_ALIGNMENT)));

static const int NFS[] = {2, 3, 4, 5, 6, 7, 8, 10, 13, 16, 25, 40, 64, 100, 150};
static const int NPS[] = {8, 9, 10, 11, 13, 17, 20, 31, 50, 100, 269, 500, 999, 1000, 1001, 1500, 3000, 10000, 50000};
static const int MS[] = {2, 3, 4, 5, 7, 8, 10, 16, 20, 36, 64, 100, 250, 700};
static const int NS[] = {6, 7, 8, 9, 11, 15, 20, 33, 50, 100, 300, 999, 1000, 1001, 4000, 20000, 70000};
#define COUNT(a) ((int)(sizeof(a) / sizeof((a)[0])))

/* Sizes whose bound fits this platform's size_t with room (the bound's own
 * size_t arithmetic wraps beyond): the estimate is the bound in double. */
static int fits(double bytes) { return bytes < 0.5 * (double)SIZE_MAX; }

/* A derived bound is the layout's own sum: >= every query of its option
 * set, and not loose beyond TIGHT times the largest of them (a term counted
 * twice or a wrong power of a size fails here, docs/workspace.md). */
#define TIGHT 1.25
static void check_tight(const char *what, int a, int b, int k, size_t largest, size_t bound)
{
    ck_assert_msg(largest > 0, "%s %d %d %d: no query answered", what, a, b, k);
    ck_assert_msg((double)bound <= TIGHT * (double)largest, "%s %d %d %d: bound %zu > %.2f x the largest "
                  "query %zu: the derivation is off", what, a, b, k, bound, TIGHT, largest);
}

static size_t max_size(size_t a, size_t b) { return a > b ? a : b; }

/* The small-baseline bounds at one window: each >= every query of its
 * option set; tight against the largest for nf >= 3 (at nf = 2 the default
 * solve refuses the planar methods that the bounds still cover). */
static int check_small_baseline_window(int nf, int np)
{
    static const int nbs[4] = { 1, 4, 8, 16 };
    const size_t any = SUBSFM_SB_WORKSPACE_MAX(nf, np), nonplanar = SUBSFM_SB_WORKSPACE_MAX_NONPLANAR(nf, np);
    const size_t paper = SUBSFM_SB_WORKSPACE_MAX_PAPER(nf, np), visible = SUBSFM_SB_VISIBLE_WORKSPACE_MAX(nf, np);
    const size_t plain = SUBSFM_SB_WORKSPACE_MAX_PLAIN(nf, np);
    size_t largest_plain = 0, largest_any = 0, largest_nonplanar = 0, largest_paper = 0, largest_visible = 0, largest_m[4] = { 0, 0, 0, 0 };
    subsfm_sb_options o;
    int method, motion, i, checked = 0;
    for (method = SUBSFM_SB_METHOD_AUTO; method <= SUBSFM_SB_METHOD_HYBRID; ++method)
        for (motion = SUBSFM_MOTION_AUTO; motion <= SUBSFM_MOTION_LINEAR; ++motion) {
            const int planar_possible = method >= SUBSFM_SB_METHOD_SINGLE_B ||
                                        (method == SUBSFM_SB_METHOD_AUTO &&
                                         (motion == SUBSFM_MOTION_AUTO || motion == SUBSFM_MOTION_PLANAR));
            size_t q = 0;
            subsfm_sb_options_init(&o);
            o.method = method;
            o.motion = motion;
            o.robust = 1;
            if (subsfm_sb_visible_workspace_size(&q, nf, np, &o) == SUBSFM_OK) {
                ck_assert_msg(q <= visible, "sb visible method %d motion %d nf %d np %d: %zu > %zu", method,
                              motion, nf, np, q, visible);
                largest_visible = max_size(largest_visible, q);
            }
            o.robust = 0;
            o.select = 0;
            if (subsfm_sb_workspace_size(&q, nf, np, &o) == SUBSFM_OK) {
                ck_assert_msg(q <= paper, "sb paper method %d motion %d nf %d np %d: %zu > %zu", method, motion,
                              nf, np, q, paper);
                largest_paper = max_size(largest_paper, q);
            }
            o.select = 1;
            o.robust = SUBSFM_SB_ROBUST_AUTO; /* the default: the robust stage's workspace where it can run */
            if (subsfm_sb_workspace_size(&q, nf, np, &o) == SUBSFM_OK) {
                ck_assert_msg(q <= any, "sb auto method %d motion %d nf %d np %d: query %zu > bound %zu", method,
                              motion, nf, np, q, any);
                largest_any = max_size(largest_any, q);
            }
            o.robust = 0;
            if (subsfm_sb_workspace_size(&q, nf, np, &o) != SUBSFM_OK) continue;
            ck_assert_msg(q <= plain, "sb method %d motion %d nf %d np %d: query %zu > bound %zu", method, motion,
                          nf, np, q, plain);
            largest_plain = max_size(largest_plain, q);
            ++checked;
            if (!planar_possible) {
                ck_assert_msg(q <= nonplanar, "sb method %d motion %d nf %d np %d: query %zu > non-planar bound "
                              "%zu", method, motion, nf, np, q, nonplanar);
                largest_nonplanar = max_size(largest_nonplanar, q);
                continue;
            }
            for (i = 0; i < 4; ++i) { /* the planar systems grow with the number of b's (10 m columns) */
                const size_t bound = SUBSFM_SB_WORKSPACE_MAX_PLANAR_M(nf, np, nbs[i]);
                o.multiple_b_count = nbs[i];
                o.select = 0; /* the paper's path: the default solve's is _MAX */
                if (subsfm_sb_workspace_size(&q, nf, np, &o) != SUBSFM_OK) continue;
                ck_assert_msg(q <= bound, "sb method %d motion %d nf %d np %d m %d: query %zu > bound %zu", method,
                              motion, nf, np, nbs[i], q, bound);
                largest_m[i] = max_size(largest_m[i], q);
            }
        }
    if (nf < 3) return checked;
    if (largest_any) check_tight("sb", nf, np, 0, largest_any, any);
    if (largest_plain) check_tight("sb plain", nf, np, 0, largest_plain, plain);
    if (largest_nonplanar) check_tight("sb non-planar", nf, np, 0, largest_nonplanar, nonplanar);
    if (largest_paper) check_tight("sb paper", nf, np, 0, largest_paper, paper);
    if (largest_visible) check_tight("sb visible", nf, np, 0, largest_visible, visible);
    for (i = 0; i < 4; ++i)
        if (largest_m[i]) check_tight("sb planar m", nf, np, nbs[i], largest_m[i], SUBSFM_SB_WORKSPACE_MAX_PLANAR_M(nf, np, nbs[i]));
    return checked;
}

START_TEST(small_baseline_bounds_cover_every_method)
{
    int a, b, checked = 0;
    for (a = 0; a < COUNT(NFS); ++a)
        for (b = 0; b < COUNT(NPS); ++b) {
            const int nf = NFS[a], np = NPS[b];
            if (!fits(8.0 * (360.0 * np + 10.0 * np * nf + 22.0 * nf * nf + 7e4))) continue;
            checked += check_small_baseline_window(nf, np);
        }
    ck_assert_int_gt(checked, 1000);
}
END_TEST

/* subsfm_proj_solve (primal, robust or not; dual) and the visible form at
 * depth k: each bound >= each query, and tight against the largest */
static int check_projective_depth(int m, int n, int k)
{
    subsfm_proj_options o;
    size_t q = 0, primal = 0, dual = 0, visible = 0;
    const size_t primal_bound = SUBSFM_PROJ_WORKSPACE_MAX(m, n, k);
    const size_t dual_bound = SUBSFM_PROJ_DUAL_WORKSPACE_MAX_ITER(m, n, k, 200);
    const size_t visible_bound = SUBSFM_PROJ_VISIBLE_WORKSPACE_MAX(m, n);
    int depths, checked = 0;
    for (depths = SUBSFM_PROJ_DEPTHS_BALANCED; depths <= SUBSFM_PROJ_DEPTHS_KINETIC; ++depths) {
        subsfm_proj_options_init(&o);
        o.acceleration = k;
        o.depths = depths;
        for (o.robust = 0; o.robust <= 1; ++o.robust) {
            if (subsfm_proj_workspace_size(&q, m, n, &o) != SUBSFM_OK) continue;
            ck_assert_msg(q <= primal_bound, "proj m %d n %d k %d depths %d robust %d: query %zu > bound %zu", m,
                          n, k, depths, o.robust, q, primal_bound);
            primal = max_size(primal, q);
            ++checked;
        }
        o.robust = 0;
        if (depths != SUBSFM_PROJ_DEPTHS_KINETIC && subsfm_proj_visible_workspace_size(&q, m, n, &o) == SUBSFM_OK) {
            ck_assert_msg(q <= visible_bound, "proj visible m %d n %d k %d: %zu > %zu", m, n, k, q, visible_bound);
            visible = max_size(visible, q);
        }
        if (depths == SUBSFM_PROJ_DEPTHS_KINETIC || n > SUBSFM_PROJ_DUAL_MAX_POINTS) continue;
        o.dual = 1;
        if (subsfm_proj_workspace_size(&q, m, n, &o) != SUBSFM_OK) continue;
        ck_assert_msg(q <= dual_bound, "dual m %d n %d k %d: query %zu > bound %zu", m, n, k, q, dual_bound);
        ck_assert_msg(q <= SUBSFM_PROJ_DUAL_WORKSPACE_MAX(m, n), "dual m %d n %d k %d: query %zu > any-depth "
                      "bound %zu", m, n, k, q, SUBSFM_PROJ_DUAL_WORKSPACE_MAX(m, n));
        dual = max_size(dual, q);
    }
    if (primal) check_tight("proj", m, n, k, primal, primal_bound);
    if (dual) check_tight("dual", m, n, k, dual, dual_bound);
    if (dual && k == SUBSFM_PROJ_ACCEL_MAX_DEPTH) check_tight("dual any depth", m, n, k, dual, SUBSFM_PROJ_DUAL_WORKSPACE_MAX(m, n));
    if (visible && k == 0) check_tight("proj visible", m, n, k, visible, visible_bound);
    return checked;
}

START_TEST(projective_bounds_cover_every_form)
{
    subsfm_proj_options o;
    int a, b, k, checked = 0;
    for (a = 0; a < COUNT(MS); ++a)
        for (b = 0; b < COUNT(NS); ++b) {
            const int m = MS[a], n = NS[b];
            size_t q = 0;
            if (!fits(8.0 * (60.0 * m * n + 4.0 * n * n + 1e4))) continue;
            for (k = 0; k <= SUBSFM_PROJ_ACCEL_MAX_DEPTH; ++k) checked += check_projective_depth(m, n, k);
            if (subsfm_proj_stream_state_size(&q, n, m) == SUBSFM_OK) {
                ck_assert_msg(q <= SUBSFM_PROJ_STREAM_STATE_MAX(n, m), "stream n %d capacity %d: %zu > %zu",
                              n, m, q, SUBSFM_PROJ_STREAM_STATE_MAX(n, m));
                check_tight("stream", n, m, 0, q, SUBSFM_PROJ_STREAM_STATE_MAX(n, m));
                ++checked;
            }
        }
    /* max_iterations beyond the default: the _ITER forms */
    subsfm_proj_options_init(&o);
    o.max_iterations = 5000;
    { /* (the bounds in variables: a stringified expansion passes C99's 4095 characters) */
        const size_t plain = SUBSFM_PROJ_WORKSPACE_MAX(10, 50, SUBSFM_PROJ_ACCEL_DEFAULT);
        const size_t primal = SUBSFM_PROJ_WORKSPACE_MAX_ITER(10, 50, SUBSFM_PROJ_ACCEL_DEFAULT, 5000);
        const size_t visible = SUBSFM_PROJ_VISIBLE_WORKSPACE_MAX_ITER(10, 50, 5000);
        const size_t dual = SUBSFM_PROJ_DUAL_WORKSPACE_MAX_ITER(10, 50, SUBSFM_PROJ_ACCEL_DEFAULT, 5000);
        size_t q = 0;
        ck_assert_int_eq(subsfm_proj_workspace_size(&q, 10, 50, &o), SUBSFM_OK);
        ck_assert_uint_gt(q, plain);
        ck_assert_uint_le(q, primal);
        ck_assert_int_eq(subsfm_proj_visible_workspace_size(&q, 10, 50, &o), SUBSFM_OK);
        ck_assert_uint_le(q, visible);
        o.dual = 1;
        ck_assert_int_eq(subsfm_proj_workspace_size(&q, 10, 50, &o), SUBSFM_OK);
        ck_assert_uint_le(q, dual);
    }
    ck_assert_int_gt(checked, 1000);
}
END_TEST

START_TEST(refine_bounds_cover_both_problems)
{
    subsfm_refine_options o;
    int a, b, planar, checked = 0;
    size_t q = 0;
    for (a = 0; a < COUNT(NFS); ++a)
        for (b = 0; b < COUNT(NPS); ++b) {
            const int nf = NFS[a], np = NPS[b];
            const size_t bound = SUBSFM_REFINE_WORKSPACE_MAX(nf, np);
            size_t largest = 0;
            if (!fits(8.0 * (64.0 * np * nf + 77.0 * nf * nf + 1e4))) continue;
            for (planar = 0; planar <= 1; ++planar) {
                subsfm_refine_options_init(&o);
                o.planar = planar;
                if (subsfm_refine_workspace_size(&q, nf, np, &o) != SUBSFM_OK) continue;
                ck_assert_msg(q <= bound, "refine planar %d nf %d np %d: %zu > %zu", planar, nf, np, q, bound);
                largest = max_size(largest, q);
                ++checked;
            }
            if (largest) check_tight("refine", nf, np, 0, largest, bound);
        }
    for (a = 0; a < COUNT(MS); ++a)
        for (b = 0; b < COUNT(NS); ++b) {
            const int m = MS[a], n = NS[b];
            const size_t bound = SUBSFM_REFINE_PROJECTIVE_WORKSPACE_MAX(m, n);
            if (!fits(8.0 * ((double)n * m * m + 105.0 * m * n + 259.0 * m * m + 1e4))) continue;
            if (subsfm_refine_projective_workspace_size(&q, m, n, NULL) != SUBSFM_OK) continue;
            ck_assert_msg(q <= bound, "refine projective m %d n %d: %zu > %zu", m, n, q, bound);
            check_tight("refine projective", m, n, 0, q, bound);
            ++checked;
        }
    ck_assert_int_gt(checked, 300);
}
END_TEST

START_TEST(static_workspaces_solve)
{
    /* a window solved in the static arrays the macros size: the bits of a
     * solve in a heap buffer of exactly the queried size */
    double x[8 * 20 * 2], R[8 * 9], T[8 * 3], Z[20], u[10 * 50 * 2], out[2][8 * 9 + 8 * 3 + 20];
    subsfm_sb_scene_options so;
    subsfm_proj_scene_options po;
    subsfm_proj_info info;
    size_t q = 0;
    tu_buffer exact;
    subsfm_sb_scene_options_init(&so);
    so.noise_px = 0.5;
    ck_assert_int_eq(subsfm_sb_scene_generate(x, R, T, Z, NULL, NULL, &so), SUBSFM_OK);
    ck_assert_int_eq(subsfm_sb_workspace_size(&q, 8, 20, NULL), SUBSFM_OK);
    ck_assert_uint_le(q, sizeof sb_static);
    exact = tu_alloc(q, 0);
    ck_assert_int_ge(subsfm_sb_solve(out[0], out[0] + 72, out[0] + 96, NULL, x, 8, 20, NULL, NULL, exact.ptr, q), 0);
    tu_free(&exact);
    ck_assert_int_ge(subsfm_sb_solve(out[1], out[1] + 72, out[1] + 96, NULL, x, 8, 20, NULL, NULL, sb_static,
                                     sizeof sb_static), 0);
    ck_assert(tu_max_abs_diff(out[0], out[1], sizeof out[0] / sizeof out[0][0]) == 0.0);
    subsfm_proj_scene_options_init(&po);
    po.m = 10;
    po.n = 50;
    po.noise_px = 0.5;
    ck_assert_int_eq(subsfm_proj_scene_generate(u, NULL, NULL, &po), SUBSFM_OK);
    memset(&info, 0, sizeof info);
    info.struct_size = sizeof info;
    ck_assert_int_ge(subsfm_proj_solve(NULL, NULL, NULL, NULL, &info, u, 10, 50, NULL, proj_static,
                                       sizeof proj_static), 0);
}
END_TEST

/* Byte counts past 4 GiB within the documented index limits: OK with a
 * 64-bit size_t, SUBSFM_ERR_SIZE_OVERFLOW with a 32-bit one, never a
 * wrapped small figure. */
START_TEST(byte_counts_that_wrap_32_bits)
{
    subsfm_sb_options o;
    subsfm_proj_options po;
    size_t q = 0;
    if ((uint64_t)SIZE_MAX > 0xFFFFFFFFu)
        fprintf(stderr, "test_workspace: 64-bit size_t: the wrap cases expect OK here "
                        "(SIZE_OVERFLOW is checked on i386 and armhf by make check-targets)\n");
    subsfm_sb_options_init(&o);
    o.motion = SUBSFM_MOTION_GENERAL;
    /* 2 np nf = 1.6e9 <= INT_MAX; about 5.6 GB of workspace */
    ck_assert_int_eq(subsfm_sb_workspace_size(&q, 8, 100000000, &o), TU_OK_IF_64BIT);
    if (TU_OK_IF_64BIT == SUBSFM_OK) ck_assert(q > (size_t)0xFFFFFFFFu);
    /* np nf = 2^31: 2 np nf wraps a 32-bit size_t to 0 in a naive pre-check */
    {
        /* never a wrapped small figure: 2 np nf > INT_MAX is beyond the
         * documented index limit, SUBSFM_ERR_BAD_SIZE with any size_t */
        ck_assert_int_eq(subsfm_sb_workspace_size(&q, 32768, 65536, &o), SUBSFM_ERR_BAD_SIZE);
    }
    ck_assert_int_eq(subsfm_refine_workspace_size(&q, 8, 20000000, NULL), TU_OK_IF_64BIT);
    ck_assert_int_eq(subsfm_refine_projective_workspace_size(&q, 10, 10000000, NULL), TU_OK_IF_64BIT);
    subsfm_proj_options_init(&po);
    ck_assert_int_eq(subsfm_proj_workspace_size(&q, 36, 10000000, &po), TU_OK_IF_64BIT);
    ck_assert_int_eq(subsfm_proj_stream_state_size(&q, 10000000, 100), TU_OK_IF_64BIT);
}
END_TEST

static Suite *workspace_suite(void)
{
    Suite *s = suite_create("workspace");
    TCase *tc = tcase_create("bounds");
    tcase_set_timeout(tc, 600);
    tcase_add_test(tc, small_baseline_bounds_cover_every_method);
    tcase_add_test(tc, projective_bounds_cover_every_form);
    tcase_add_test(tc, refine_bounds_cover_both_problems);
    tcase_add_test(tc, static_workspaces_solve);
    tcase_add_test(tc, byte_counts_that_wrap_32_bits);
    suite_add_tcase(s, tc);
    return s;
}

int main(void) { return tu_run_suite(workspace_suite()); }
