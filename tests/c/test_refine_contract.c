/* test_refine_contract.c - Check suite for the contract breaks of issue 15 in
 * src/refine (the reliability probe of 2026-12-19, D5, D6, W5, W6): results
 * that do not depend on the start's units, robust scales that underflow,
 * identical and duplicate tracks, the size of the reduced camera system, and
 * observations too large to square. Each case failed before its fix. */
#include "testutil.h"
#include "test_refine_scenes.h"

typedef struct run {
    double R[NF * 9], T[NF * 3], Z[NP], X[NP * 3];
    subsfm_refine_report rep;
    int status;
} run;

static int calibrated(run *o, const double *x, const unsigned char *vis, const double *R,
                      const double *T, const double *X, const subsfm_refine_options *opts)
{
    size_t sz = 0;
    tu_buffer ws;
    ck_assert_int_eq(subsfm_refine_workspace_size(&sz, NF, NP, NULL), SUBSFM_OK);
    ws = tu_alloc(sz, 0);
    subsfm_refine_report_init(&o->rep);
    o->status = subsfm_refine_solve_visible(o->R, o->T, o->Z, o->X, NULL, &o->rep, NULL, x, vis, R, T,
                                            NULL, X, NULL, NF, NP, opts, ws.ptr, sz);
    tu_free(&ws);
    return o->status;
}

/* The status of a projective solve whose workspace is sized for the defaults. */
static int projective_status(const double *u, const double *P, const double *X,
                             const subsfm_refine_options *opts)
{
    proj_out o;
    size_t sz = 0;
    tu_buffer ws;
    int st;
    ck_assert_int_eq(subsfm_refine_projective_workspace_size(&sz, PM, PN, NULL), SUBSFM_OK);
    ws = tu_alloc(sz, 0);
    st = subsfm_refine_projective_solve(o.P, o.X, NULL, NULL, u, P, X, PM, PN, opts, ws.ptr, sz);
    tu_free(&ws);
    return st;
}

/* The status of a projective solve through the mask entry point, every
 * entry observed (the visible path's own distinct-track check). */
static int projective_masked_status(const double *u, const double *P, const double *X)
{
    unsigned char vis[PM * PN];
    proj_out o;
    size_t sz = 0;
    tu_buffer ws;
    int st;
    memset(vis, 1, sizeof vis);
    ck_assert_int_eq(subsfm_refine_projective_visible_workspace_size(&sz, vis, PM, PN, NULL), SUBSFM_OK);
    ws = tu_alloc(sz, 0);
    st = subsfm_refine_projective_solve_visible(o.P, o.X, NULL, NULL, u, vis, P, X, PM, PN, NULL, ws.ptr, sz);
    tu_free(&ws);
    return st;
}

static void scale_start(double *T, double *X, const double *T0, const double *X0, double f)
{
    int k;
    for (k = 0; k < NF * 3; ++k) T[k] = T0[k] * f;
    for (k = 0; k < NP * 3; ++k) X[k] = X0[k] * f;
}

/* D5: the start (T, X) in units 1e12 or 1e-20 times the scene's (the probe
 * saw 3 iterations at 2.5x the minimum cost, and 5% above it) reaches the
 * minimum of the unscaled start, scaled; a power of two gives the same bits. */
START_TEST(calibrated_result_independent_of_start_units)
{
    scene s;
    double R[NF * 9], T0[NF * 3], X0[NP * 3], T[NF * 3], X[NP * 3];
    const double scales[] = { 1e12, 1e-20, 1e10, 1e-12 };
    subsfm_refine_options o;
    run ref, out;
    int k, j;
    draw_scene(&s, 11, 0, 0.15, 0.5);
    perturb(R, T0, X0, &s, 12, 1.0, 0.03);
    subsfm_refine_options_init(&o);
    o.focal_px = FOCAL;
    ck_assert_int_eq(calibrated(&ref, s.x, NULL, R, T0, X0, &o), SUBSFM_OK);
    ck_assert_double_lt(ref.rep.final_cost, 0.5 * ref.rep.initial_cost);
    for (k = 0; k < 4; ++k) {
        scale_start(T, X, T0, X0, scales[k]);
        ck_assert_int_eq(calibrated(&out, s.x, NULL, R, T, X, &o), SUBSFM_OK);
        ck_assert_double_eq_tol(out.rep.final_cost, ref.rep.final_cost, 1e-9 * ref.rep.final_cost);
        ck_assert_double_lt(tu_max_abs_diff(out.R, ref.R, NF * 9), 1e-7);
        for (j = 0; j < NF * 3; ++j)
            ck_assert_double_eq_tol(out.T[j] / scales[k], ref.T[j], 1e-7 * sf_norm(ref.T, NF * 3));
        for (j = 0; j < NP; ++j) ck_assert_double_eq_tol(out.Z[j] / scales[k], ref.Z[j], 1e-7 * ref.Z[j]);
    }
    scale_start(T, X, T0, X0, ldexp(1.0, 40));
    ck_assert_int_eq(calibrated(&out, s.x, NULL, R, T, X, &o), SUBSFM_OK);
    ck_assert(memcmp(out.R, ref.R, sizeof ref.R) == 0);
    ck_assert(out.rep.final_cost == ref.rep.final_cost && out.rep.iterations == ref.rep.iterations);
    for (j = 0; j < NF * 3; ++j) ck_assert(ldexp(out.T[j], -40) == ref.T[j]);
    for (j = 0; j < NP; ++j) ck_assert(ldexp(out.Z[j], -40) == ref.Z[j]);
}
END_TEST

/* D5, projective: cameras in units 1e12 and points in units 1e-9 of the
 * scene's reach the same minimum as the scene's own units. */
START_TEST(projective_result_independent_of_start_units)
{
    pscene s;
    double P0[PM * 12], X0[4 * PN], P[PM * 12], X[4 * PN];
    proj_out ref, out;
    int k;
    draw_projective(&s, 21, 1.0);
    perturb_projective(P0, X0, &s, 22, 1e-3);
    ck_assert_int_eq(solve_projective(&ref, s.u, P0, X0, NULL), SUBSFM_OK);
    for (k = 0; k < PM * 12; ++k) P[k] = P0[k] * 1e12;
    for (k = 0; k < 4 * PN; ++k) X[k] = X0[k] * 1e-9;
    ck_assert_int_eq(solve_projective(&out, s.u, P, X, NULL), SUBSFM_OK);
    ck_assert_double_eq_tol(out.rep.final_cost, ref.rep.final_cost, 1e-9 * ref.rep.final_cost);
    for (k = 0; k < PM * 12; ++k) ck_assert_double_eq_tol(out.P[k] * 1e-12, ref.P[k], 1e-6 * 1e3);
}
END_TEST

/* D5 (robust variant): a loss scale whose square underflows or overflows
 * was OK with zero iterations (Huber: rho identically 0) or
 * POINT_AT_INFINITY (Cauchy: 0 log(inf)); it is now BAD_OPTION in the
 * solvers and the workspace queries. A tiny scale that does not underflow
 * still refines. */
START_TEST(robust_scale_out_of_range_is_bad_option)
{
    scene s;
    pscene ps;
    double R[NF * 9], T[NF * 3], X[NP * 3];
    const double bad[] = { 1e-200, 1e200 };
    subsfm_refine_options o;
    size_t sz;
    run out;
    int loss, k;
    draw_scene(&s, 31, 0, 0.2, 1.0);
    perturb(R, T, X, &s, 32, 1.0, 0.03);
    draw_projective(&ps, 33, 1.0);
    for (loss = SUBSFM_LOSS_HUBER; loss <= SUBSFM_LOSS_CAUCHY; ++loss)
        for (k = 0; k < 2; ++k) {
            subsfm_refine_options_init(&o);
            o.loss = loss;
            o.loss_scale_px = bad[k];
            ck_assert_int_eq(calibrated(&out, s.x, NULL, R, T, X, &o), SUBSFM_ERR_BAD_OPTION);
            ck_assert_int_eq(subsfm_refine_workspace_size(&sz, NF, NP, &o), SUBSFM_ERR_BAD_OPTION);
            ck_assert_int_eq(projective_status(ps.u, ps.P, ps.X, &o), SUBSFM_ERR_BAD_OPTION);
            ck_assert_int_eq(subsfm_refine_projective_workspace_size(&sz, PM, PN, &o),
                             SUBSFM_ERR_BAD_OPTION);
        }
    subsfm_refine_options_init(&o);
    o.loss = SUBSFM_LOSS_CAUCHY;
    o.loss_scale_px = 1e-150; /* c^2 = 1e-300: s / c^2 overflows for the large residuals */
    ck_assert_int_eq(calibrated(&out, s.x, NULL, R, T, X, &o), SUBSFM_OK);
    ck_assert(isfinite(out.rep.final_cost) && out.rep.final_cost < out.rep.initial_cost);
    ck_assert_int_gt(out.rep.iterations, 0);
}
END_TEST

/* W5: all tracks identical (cost to 1e-31, cameras arbitrary), or only a
 * few distinct tracks repeated, is DEGENERATE in both refinements; a scene
 * with one duplicated track is still well posed and refines. */
START_TEST(identical_tracks_are_degenerate)
{
    scene s;
    pscene ps;
    double R[NF * 9], T[NF * 3], X[NP * 3], x[NF * NP * 2], u[PM * PN * 2];
    unsigned char vis[NF * NP];
    run out;
    proj_out pout;
    int i, p, a;
    draw_scene(&s, 41, 0, 0.2, 1.0);
    perturb(R, T, X, &s, 42, 1.0, 0.03);
    for (i = 0; i < NF; ++i)
        for (p = 0; p < NP; ++p)
            for (a = 0; a < 2; ++a) x[2 * (i * NP + p) + a] = s.x[2 * (i * NP) + a];
    ck_assert_int_eq(calibrated(&out, x, NULL, R, T, X, NULL), SUBSFM_ERR_DEGENERATE);
    memset(vis, 1, sizeof vis);
    ck_assert_int_eq(calibrated(&out, x, vis, R, T, X, NULL), SUBSFM_ERR_DEGENERATE);
    /* 3 distinct tracks: 48 residuals for 41 + 9 unknowns */
    for (i = 0; i < NF; ++i)
        for (p = 0; p < NP; ++p)
            for (a = 0; a < 2; ++a) x[2 * (i * NP + p) + a] = s.x[2 * (i * NP + p % 3) + a];
    ck_assert_int_eq(calibrated(&out, x, NULL, R, T, X, NULL), SUBSFM_ERR_DEGENERATE);
    /* one track copied onto another: well posed */
    memcpy(x, s.x, sizeof x);
    for (i = 0; i < NF; ++i)
        for (a = 0; a < 2; ++a) x[2 * (i * NP + 5) + a] = x[2 * (i * NP + 4) + a];
    ck_assert_int_eq(calibrated(&out, x, NULL, R, T, X, NULL), SUBSFM_OK);
    draw_projective(&ps, 43, 1.0);
    for (i = 0; i < PM; ++i)
        for (p = 0; p < PN; ++p)
            for (a = 0; a < 2; ++a) u[2 * (i * PN + p) + a] = ps.u[2 * (i * PN) + a];
    ck_assert_int_eq(solve_projective(&pout, u, ps.P, ps.X, NULL), SUBSFM_ERR_DEGENERATE);
    ck_assert_int_eq(projective_masked_status(u, ps.P, ps.X), SUBSFM_ERR_DEGENERATE);
    /* projective, one track copied onto another: well posed */
    memcpy(u, ps.u, sizeof u);
    for (i = 0; i < PM; ++i)
        for (a = 0; a < 2; ++a) u[2 * (i * PN + 5) + a] = u[2 * (i * PN + 4) + a];
    ck_assert_int_eq(solve_projective(&pout, u, ps.P, ps.X, NULL), SUBSFM_OK);
    ck_assert_int_eq(projective_masked_status(u, ps.P, ps.X), SUBSFM_OK);
}
END_TEST

/* D6: the reduced camera system (6 nf - 7 unknowns, planar 5 nf - 4,
 * projective 11 m - 15) is indexed by LAPACK with an int: its size is
 * limited to 46340 unknowns (nc^2 < 2^31). Past it the queries gave a size
 * (34 GB) and the solver computed nc * nc in int. (Just inside the limit the
 * workspace passes 4 GiB: SIZE_OVERFLOW with a 32-bit size_t.) */
START_TEST(reduced_camera_system_size_limit)
{
    subsfm_refine_options o;
    size_t sz;
    subsfm_refine_options_init(&o);
    ck_assert_int_eq(subsfm_refine_workspace_size(&sz, 7724, 4, &o), TU_OK_IF_64BIT);
    ck_assert_int_eq(subsfm_refine_workspace_size(&sz, 7725, 4, &o), SUBSFM_ERR_BAD_SIZE);
    o.planar = 1;
    ck_assert_int_eq(subsfm_refine_workspace_size(&sz, 9268, 4, &o), TU_OK_IF_64BIT);
    ck_assert_int_eq(subsfm_refine_workspace_size(&sz, 9269, 4, &o), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_refine_projective_workspace_size(&sz, 4214, 8, NULL), TU_OK_IF_64BIT);
    ck_assert_int_eq(subsfm_refine_projective_workspace_size(&sz, 4215, 8, NULL), SUBSFM_ERR_BAD_SIZE);
    /* the solvers check the sizes before they read an array (these hold one
     * small scene: a read would be past their ends, which ASan reports) */
    {
        scene s;
        pscene ps;
        double R[NF * 9], T[NF * 3], X[NP * 3];
        run out;
        proj_out pout;
        char ws[64];
        draw_scene(&s, 61, 0, 0.2, 1.0);
        perturb(R, T, X, &s, 62, 1.0, 0.03);
        ck_assert_int_eq(subsfm_refine_solve(out.R, out.T, out.Z, NULL, NULL, NULL, NULL, s.x, R, T, NULL, X, NULL,
                                             7725, 4, NULL, ws, sizeof ws), SUBSFM_ERR_BAD_SIZE);
        draw_projective(&ps, 63, 1.0);
        ck_assert_int_eq(subsfm_refine_projective_solve(pout.P, pout.X, NULL, NULL, ps.u, ps.P, ps.X, 4215, 8, NULL,
                                                        ws, sizeof ws), SUBSFM_ERR_BAD_SIZE);
    }
}
END_TEST

/* W6: one observation of 1e308 (finite, but its squared residual
 * overflows) was reported as a point at infinity; an observed coordinate
 * beyond 1e100 is now NONFINITE, and an unobserved one is never read. */
START_TEST(absurd_observation_is_nonfinite)
{
    scene s;
    pscene ps;
    double R[NF * 9], T[NF * 3], X[NP * 3], x[NF * NP * 2], u[PM * PN * 2];
    unsigned char vis[NF * NP];
    run out;
    proj_out pout;
    draw_scene(&s, 51, 0, 0.2, 1.0);
    perturb(R, T, X, &s, 52, 1.0, 0.03);
    memcpy(x, s.x, sizeof x);
    x[2 * (3 * NP + 7)] = 1e308;
    ck_assert_int_eq(calibrated(&out, x, NULL, R, T, X, NULL), SUBSFM_ERR_NONFINITE);
    x[2 * (3 * NP + 7)] = -1e101;
    ck_assert_int_eq(calibrated(&out, x, NULL, R, T, X, NULL), SUBSFM_ERR_NONFINITE);
    memset(vis, 1, sizeof vis);
    ck_assert_int_eq(calibrated(&out, x, vis, R, T, X, NULL), SUBSFM_ERR_NONFINITE);
    vis[3 * NP + 7] = 0;
    ck_assert_int_eq(calibrated(&out, x, vis, R, T, X, NULL), SUBSFM_OK);
    draw_projective(&ps, 53, 1.0);
    memcpy(u, ps.u, sizeof u);
    u[2 * (2 * PN + 3) + 1] = 1e308;
    ck_assert_int_eq(solve_projective(&pout, u, ps.P, ps.X, NULL), SUBSFM_ERR_NONFINITE);
}
END_TEST

static int all_bytes(const void *p, size_t n, unsigned char b)
{
    const unsigned char *c = (const unsigned char *)p;
    size_t k;
    for (k = 0; k < n; ++k)
        if (c[k] != b) return 0;
    return 1;
}

/* The cost of P[m][3][4], X[4][n] against u in pixels, each P_i and X_j
 * first divided by the power of two that brings its largest entry into
 * [0.5, 1) (exact; the projections do not change): P_i X_j itself may
 * overflow when a start is near DBL_MAX. */
static double projective_cost_scaled(const double *P, const double *X, const double *u, int m, int n)
{
    double cost = 0.0;
    int i, j, r, c, eP, eX;
    for (i = 0; i < m; ++i) {
        double big = 0.0;
        for (c = 0; c < 12; ++c) big = fmax(big, fabs(P[12 * i + c]));
        frexp(big, &eP);
        for (j = 0; j < n; ++j) {
            double y[3], ex, ey;
            big = 0.0;
            for (c = 0; c < 4; ++c) big = fmax(big, fabs(X[c * n + j]));
            frexp(big, &eX);
            for (r = 0; r < 3; ++r) {
                y[r] = 0.0;
                for (c = 0; c < 4; ++c) y[r] += ldexp(P[12 * i + 4 * r + c], -eP) * ldexp(X[c * n + j], -eX);
            }
            ex = y[0] / y[2] - u[2 * (i * n + j)];
            ey = y[1] / y[2] - u[2 * (i * n + j) + 1];
            cost += ex * ex + ey * ey;
        }
    }
    return cost;
}

/* The fuzzer's tests/fuzz/known/refine_projective_cost.crash, rebuilt: the
 * generator's 5 x 7 scene (seed 255), the harness's start off the truth,
 * u[27] and P[50] negated, X[6] = 1e4, X[10] = -1e308, X[22] = -0. The solve
 * is right (NOT_CONVERGED after 100 iterations, final cost 17815 from
 * 2.7e10, the cost of the returned P, X to rounding): the harness's own recomputation overflowed on X_3, whose
 * norm 1e308 the result keeps, and read NaN. */
START_TEST(projective_fuzz_start_near_dbl_max)
{
    enum { M = 5, N = 7 };
    subsfm_proj_scene_options so;
    subsfm_refine_report rep;
    double u[M * N * 2], P[M * 12], X[4 * N], Po[M * 12], Xo[4 * N], nx = 0.0;
    size_t sz;
    tu_buffer ws;
    int k;
    subsfm_proj_scene_options_init(&so);
    so.m = M;
    so.n = N;
    so.seed = 255;
    ck_assert_int_eq(subsfm_proj_scene_generate(u, P, X, &so), SUBSFM_OK);
    for (k = 12; k < M * 12; ++k) P[k] *= 1.0 + 1e-3 * (double)(k % 7 - 3);
    for (k = 0; k < 3 * N; ++k) X[k] += (double)(k % 5 - 2);
    u[27] = -u[27];
    P[50] = -P[50];
    X[6] = 1e4;
    X[10] = -1e308;
    X[22] = -0.0;
    ck_assert_int_eq(subsfm_refine_projective_workspace_size(&sz, M, N, NULL), SUBSFM_OK);
    ws = tu_alloc(sz, 0);
    subsfm_refine_report_init(&rep);
    ck_assert_int_eq(subsfm_refine_projective_solve(Po, Xo, &rep, NULL, u, P, X, M, N, NULL, ws.ptr, sz),
                     SUBSFM_NOT_CONVERGED);
    ck_assert_int_eq(rep.iterations, 100);
    ck_assert_double_lt(rep.final_cost, 1e-5 * rep.initial_cost);
    ck_assert_double_eq_tol(projective_cost_scaled(Po, Xo, u, M, N), rep.final_cost, 1e-12 * rep.initial_cost);
    for (k = 0; k < 4; ++k) nx = fmax(nx, fabs(Xo[k * N + 3]));
    ck_assert_double_gt(nx, 1e307); /* X_3 keeps its norm */
    tu_free(&ws);
}
END_TEST

/* A start so near DBL_MAX that the result, in its units, is beyond it:
 * projective X_3 = 0.9 * 2^1024 (1, 1, 1, 1), whose norm 3.2e308 is not a
 * double, and calibrated T 1.3 times too large with the farthest point at
 * 1.7e308 (the points grow by 1.3). Both returned OK with Inf entries in
 * X_out; now SUBSFM_ERR_NONFINITE, the outputs untouched. At 1e300 both
 * refine. */
START_TEST(result_beyond_dbl_max_is_nonfinite)
{
    pscene ps;
    scene s;
    proj_out po;
    double P[PM * 12], X[4 * PN], R[NF * 9], T[NF * 3], Xc[NP * 3], T0[NF * 3], X0[NP * 3], big = 0.0, f;
    subsfm_refine_options o;
    run out;
    int k;
    subsfm_refine_options_init(&o);
    o.focal_px = FOCAL;
    draw_projective(&ps, 21, 1.0);
    perturb_projective(P, X, &ps, 22, 1e-3);
    for (k = 0; k < 4; ++k) X[k * PN + 3] = ldexp(0.9, 1024);
    memset(po.X, 0x5A, sizeof po.X);
    ck_assert_int_eq(solve_projective(&po, ps.u, P, X, NULL), SUBSFM_ERR_NONFINITE);
    ck_assert(all_bytes(po.X, sizeof po.X, 0x5A));
    for (k = 0; k < 4; ++k) X[k * PN + 3] = 1e300;
    ck_assert_int_eq(solve_projective(&po, ps.u, P, X, NULL), SUBSFM_OK);
    ck_assert(sf_all_finite(po.X, 4 * PN));
    draw_scene(&s, 11, 0, 0.15, 0.5);
    perturb(R, T0, X0, &s, 12, 1.0, 0.03);
    for (k = 0; k < NP * 3; ++k) big = fmax(big, fabs(X0[k]));
    f = 1.7e308 / big;
    scale_start(T, Xc, T0, X0, f);
    for (k = 0; k < NF * 3; ++k) T[k] *= 1.3;
    memset(out.X, 0x5A, sizeof out.X);
    ck_assert_int_eq(calibrated(&out, s.x, NULL, R, T, Xc, &o), SUBSFM_ERR_NONFINITE);
    ck_assert(all_bytes(out.X, sizeof out.X, 0x5A));
    scale_start(T, Xc, T0, X0, 1e300 / big);
    for (k = 0; k < NF * 3; ++k) T[k] *= 1.3;
    ck_assert_int_eq(calibrated(&out, s.x, NULL, R, T, Xc, &o), SUBSFM_OK);
    ck_assert(sf_all_finite(out.X, NP * 3));
}
END_TEST

static Suite *refine_contract_suite(void)
{
    Suite *s = suite_create("refine_contract");
    TCase *tc = tcase_create("contract");
    tcase_set_timeout(tc, 120);
    tcase_add_test(tc, calibrated_result_independent_of_start_units);
    tcase_add_test(tc, projective_result_independent_of_start_units);
    tcase_add_test(tc, robust_scale_out_of_range_is_bad_option);
    tcase_add_test(tc, identical_tracks_are_degenerate);
    tcase_add_test(tc, reduced_camera_system_size_limit);
    tcase_add_test(tc, absurd_observation_is_nonfinite);
    tcase_add_test(tc, projective_fuzz_start_near_dbl_max);
    tcase_add_test(tc, result_beyond_dbl_max_is_nonfinite);
    suite_add_tcase(s, tc);
    return s;
}

int main(void) { return tu_run_suite(refine_contract_suite()); }
