/* test_refine.c - Check suite for src/refine: calibrated (general and planar)
 * and projective Levenberg-Marquardt. Scenes are drawn here (Table 1 of paper
 * 000 for the calibrated ones; random cameras around a point cloud for the
 * projective ones) so the suite depends on nothing but src/refine and core. */
#include "testutil.h"
#include "core/core.h"
#include "refine/refine.h"
#ifndef SUBSFM_ASAN
#include "alloc_count.h"
#endif

#include "test_refine_scenes.h"

/* Angle between two n-vectors, 2 atan2(|a^ - b^|, |a^ + b^|): accurate near 0. */
static double angle_deg(const double *a, const double *b, int n)
{
    double aa = 0.0, bb = 0.0, dm = 0.0, dp = 0.0;
    int k;
    for (k = 0; k < n; ++k) { aa += a[k] * a[k]; bb += b[k] * b[k]; }
    aa = sqrt(aa);
    bb = sqrt(bb);
    for (k = 0; k < n; ++k) {
        double u = a[k] / aa, v = b[k] / bb;
        dm += (u - v) * (u - v);
        dp += (u + v) * (u + v);
    }
    return 2.0 * atan2(sqrt(dm), sqrt(dp)) * 180.0 / PI;
}

typedef struct calib_out {
    double R[NF * 9], T[NF * 3], Z[NP], X[NP * 3], n[3], hist[1001];
    subsfm_refine_report rep;
    int status;
} calib_out;

static int solve_calibrated(calib_out *o, const double *x, const double *R, const double *T,
                            const double *X, const double *normal, const subsfm_refine_options *opts)
{
    size_t sz = 0;
    tu_buffer ws;
    int planar = opts != NULL ? opts->planar : 0;
    subsfm_refine_options defaults;
    subsfm_refine_options_init(&defaults);
    if (opts == NULL) opts = &defaults;
    ck_assert_int_eq(subsfm_refine_workspace_size(&sz, NF, NP, opts), SUBSFM_OK);
    ws = tu_alloc(sz, 0);
    subsfm_refine_report_init(&o->rep);
    o->status = subsfm_refine_solve(o->R, o->T, o->Z, o->X, o->n, &o->rep, o->hist, x, R, T, NULL, X,
                                    normal, NF, NP, opts, ws.ptr, sz);
    (void)planar;
    tu_free(&ws);
    return o->status;
}

static double rms(double cost, int nf, int np) { return sqrt(cost / (2.0 * nf * np)); }

START_TEST(calibrated_noise_free_reaches_machine_precision)
{
    scene s;
    double R[NF * 9], T[NF * 3], X[NP * 3], scale;
    calib_out o;
    int i, k;
    draw_scene(&s, 11, 0, 0.15, 0.0);
    perturb(R, T, X, &s, 12, 2.0, 0.1);
    ck_assert_int_eq(solve_calibrated(&o, s.x, R, T, X, NULL, NULL), SUBSFM_OK);
    ck_assert_double_lt(rms(o.rep.final_cost, NF, NP), 1e-14);
    ck_assert_double_gt(o.rep.initial_cost, 1e-6);
    ck_assert_double_lt(rotation_error_deg(s.R, o.R, NF), 1e-9);
    ck_assert_double_lt(angle_deg(s.T + 3, o.T + 3, 3 * (NF - 1)), 1e-9);
    ck_assert_double_lt(angle_deg(s.Z, o.Z, NP), 1e-9);
    /* the result is the truth up to the one global scale */
    scale = o.Z[0] / s.Z[0];
    for (k = 0; k < NP; ++k) ck_assert_double_eq_tol(o.Z[k], scale * s.Z[k], 1e-9 * s.Z[k]);
    for (k = 3; k < 3 * NF; ++k) ck_assert_double_eq_tol(o.T[k], scale * s.T[k], 1e-9 * s.Z[0]);
    /* frame 0 stays the identity; the cost never rises */
    for (k = 0; k < 9; ++k) ck_assert(o.R[k] == (k % 4 == 0 ? 1.0 : 0.0));
    for (i = 0; i < o.rep.iterations; ++i) ck_assert(o.hist[i + 1] <= o.hist[i]);
    ck_assert(o.hist[0] == o.rep.initial_cost);
    ck_assert(o.hist[o.rep.iterations] == o.rep.final_cost);
}
END_TEST

START_TEST(calibrated_planar_noise_free_reaches_machine_precision)
{
    scene s;
    double R[NF * 9], T[NF * 3], X[NP * 3], n0[3];
    calib_out o;
    subsfm_refine_options opts;
    int i, a;
    draw_scene(&s, 21, 1, 0.15, 0.0);
    perturb(R, T, X, &s, 22, 2.0, 0.1);
    /* a start normal 5 degrees off; the start centres leave the plane too */
    for (a = 0; a < 3; ++a) n0[a] = s.n[a] + 0.09 * (a == 0 ? 1.0 : -0.5);
    subsfm_refine_options_init(&opts);
    opts.planar = 1;
    ck_assert_int_eq(solve_calibrated(&o, s.x, R, T, X, n0, &opts), SUBSFM_OK);
    ck_assert_double_lt(rms(o.rep.final_cost, NF, NP), 1e-14);
    ck_assert_double_lt(rotation_error_deg(s.R, o.R, NF), 1e-9);
    ck_assert_double_lt(angle_deg(s.T + 3, o.T + 3, 3 * (NF - 1)), 1e-9);
    ck_assert_double_lt(fmin(angle_deg(s.n, o.n, 3), 180.0 - angle_deg(s.n, o.n, 3)), 1e-9);
    ck_assert_double_eq_tol(sf_norm3(o.n), 1.0, 1e-14);
    for (i = 1; i < NF; ++i) ck_assert_double_lt(fabs(sf_dot3(o.n, o.T + 3 * i)), 1e-12 * s.Z[0]);
    /* without a start normal it takes the direction of least spread of the centres */
    ck_assert_int_eq(solve_calibrated(&o, s.x, R, T, X, NULL, &opts), SUBSFM_OK);
    ck_assert_double_lt(rms(o.rep.final_cost, NF, NP), 1e-14);
}
END_TEST

/* Starting from Z (points on the frame-0 rays) gives the same as from X = Z x. */
START_TEST(calibrated_start_from_depths)
{
    scene s;
    double R[NF * 9], T[NF * 3], X[NP * 3], Z[NP];
    calib_out o1, o2;
    size_t sz;
    tu_buffer ws;
    int p, a;
    draw_scene(&s, 31, 0, 0.2, 1.0);
    perturb(R, T, X, &s, 32, 1.0, 0.05);
    for (p = 0; p < NP; ++p) {
        Z[p] = X[3 * p + 2];
        for (a = 0; a < 2; ++a) X[3 * p + a] = Z[p] * s.x[2 * p + a];
    }
    ck_assert_int_eq(subsfm_refine_workspace_size(&sz, NF, NP, NULL), SUBSFM_OK);
    ws = tu_alloc(sz, 0);
    subsfm_refine_report_init(&o1.rep);
    ck_assert_int_eq(subsfm_refine_solve(o1.R, o1.T, o1.Z, NULL, NULL, &o1.rep, NULL, s.x, R, T, Z, NULL,
                                         NULL, NF, NP, NULL, ws.ptr, sz), SUBSFM_OK);
    tu_free(&ws);
    ck_assert_int_eq(solve_calibrated(&o2, s.x, R, T, X, NULL, NULL), SUBSFM_OK);
    ck_assert(o1.rep.final_cost == o2.rep.final_cost);
    ck_assert(memcmp(o1.Z, o2.Z, sizeof o1.Z) == 0);
    ck_assert_double_lt(tu_max_abs_diff(o1.R, o2.R, NF * 9), 1e-300);
    ck_assert_double_lt(o1.rep.final_cost, o1.rep.initial_cost);
}
END_TEST

/* Central differences of the residuals through the problem's own update. */
static double jacobian_mismatch_calibrated(const scene *s, const double *R, const double *T,
                                           const double *X, const double *normal, int planar)
{
    int nu = 0, rows = 2 * NF * NP, j, k;
    size_t sz;
    subsfm_refine_options o;
    tu_buffer ws;
    double *J, *Jfd, *rp, *rm, *r0, *delta, worst = 0.0, scale = 0.0;
    subsfm_refine_options_init(&o);
    o.planar = planar;
    ck_assert_int_eq(subsfm_refine_workspace_size(&sz, NF, NP, &o), SUBSFM_OK);
    ws = tu_alloc(sz, 0);
    ck_assert_int_eq(sf_refine_calibrated_probe(NULL, NULL, &nu, NULL, s->x, R, T, X, normal, NF, NP,
                                                planar, ws.ptr, sz), SUBSFM_OK);
    J = malloc(sizeof(double) * rows * nu);
    Jfd = malloc(sizeof(double) * rows * nu);
    rp = malloc(sizeof(double) * rows);
    rm = malloc(sizeof(double) * rows);
    r0 = malloc(sizeof(double) * rows);
    delta = calloc((size_t)nu, sizeof(double));
    ck_assert_int_eq(sf_refine_calibrated_probe(r0, J, &nu, NULL, s->x, R, T, X, normal, NF, NP, planar,
                                                ws.ptr, sz), SUBSFM_OK);
    for (j = 0; j < nu; ++j) {
        /* steps of ~1e-6 relative: rotations in radians, lengths of ~100 */
        double h = j < nu - 3 * NP ? 1e-6 : 1e-4;
        delta[j] = h;
        ck_assert_int_eq(sf_refine_calibrated_probe(rp, NULL, &nu, delta, s->x, R, T, X, normal, NF, NP,
                                                    planar, ws.ptr, sz), SUBSFM_OK);
        delta[j] = -h;
        ck_assert_int_eq(sf_refine_calibrated_probe(rm, NULL, &nu, delta, s->x, R, T, X, normal, NF, NP,
                                                    planar, ws.ptr, sz), SUBSFM_OK);
        delta[j] = 0.0;
        for (k = 0; k < rows; ++k) Jfd[k * nu + j] = (rp[k] - rm[k]) / (2.0 * h);
    }
    for (k = 0; k < rows * nu; ++k) {
        scale = fmax(scale, fabs(J[k]));
        worst = fmax(worst, fabs(J[k] - Jfd[k]));
    }
    free(J); free(Jfd); free(rp); free(rm); free(r0); free(delta);
    tu_free(&ws);
    return worst / scale;
}

START_TEST(calibrated_jacobians_match_finite_differences)
{
    scene s;
    double R[NF * 9], T[NF * 3], X[NP * 3], n0[3] = { 0.2, 0.9, -0.3 };
    draw_scene(&s, 41, 0, 0.3, 1.0);
    perturb(R, T, X, &s, 42, 3.0, 0.1);
    ck_assert_double_lt(jacobian_mismatch_calibrated(&s, R, T, X, NULL, 0), 1e-7);
    ck_assert_double_lt(jacobian_mismatch_calibrated(&s, R, T, X, n0, 1), 1e-7);
}
END_TEST

/* Robust loss: 10% of the tracks get gross errors of 20-50 px in every
 * frame. Over several scenes, the errors of the clean parameters with the
 * Cauchy loss (scale 2 px) stay within 1.5x of those of the run on the
 * uncorrupted data; without a robust loss they are far worse. */
START_TEST(robust_loss_resists_corrupted_tracks)
{
    const int trials = 12, nbad = NP / 10;
    double sum_clean[3] = { 0, 0, 0 }, sum_cauchy[3] = { 0, 0, 0 }, sum_huber[3] = { 0, 0, 0 },
           sum_plain[3] = { 0, 0, 0 };
    int t, k;
    for (t = 0; t < trials; ++t) {
        scene s;
        sf_rng g;
        double xb[NF * NP * 2], Zc[NP];
        calib_out o;
        subsfm_refine_options opts;
        int i, p, variant;
        draw_scene(&s, 100 + t, 0, 0.3, 1.0);
        memcpy(xb, s.x, sizeof xb);
        sf_rng_seed(&g, 500 + t);
        for (p = 0; p < nbad; ++p)
            for (i = 0; i < NF; ++i) {
                double mag = sf_rng_uniform_in(&g, 20.0, 50.0) / FOCAL, ang = 2.0 * PI * sf_rng_uniform(&g);
                xb[2 * (i * NP + p)] += mag * cos(ang);
                xb[2 * (i * NP + p) + 1] += mag * sin(ang);
            }
        for (variant = 0; variant < 4; ++variant) {
            double *sum = variant == 0 ? sum_clean : variant == 1 ? sum_cauchy : variant == 2 ? sum_huber : sum_plain;
            subsfm_refine_options_init(&opts);
            opts.focal_px = FOCAL;
            opts.loss_scale_px = 2.0;
            opts.loss = variant == 1 ? SUBSFM_LOSS_CAUCHY : variant == 2 ? SUBSFM_LOSS_HUBER : SUBSFM_LOSS_NONE;
            ck_assert_int_ge(solve_calibrated(&o, variant == 0 ? s.x : xb, s.R, s.T, s.X, NULL, &opts), 0);
            for (p = nbad; p < NP; ++p) Zc[p - nbad] = o.Z[p];
            sum[0] += rotation_error_deg(s.R, o.R, NF);
            sum[1] += angle_deg(s.T + 3, o.T + 3, 3 * (NF - 1));
            sum[2] += angle_deg(s.Z + nbad, Zc, NP - nbad);
        }
    }
    for (k = 0; k < 3; ++k) {
        ck_assert_double_le(sum_cauchy[k], 1.5 * sum_clean[k]);
        /* Huber bounds the influence of a gross error but does not remove it:
         * measured about 1.05-1.5x of clean, far better than no robust loss */
        ck_assert_double_le(sum_huber[k], 0.5 * sum_plain[k]);
        ck_assert_double_gt(sum_plain[k], 3.0 * sum_clean[k]);
    }
}
END_TEST

START_TEST(calibrated_every_status)
{
    scene s;
    double R[NF * 9], T[NF * 3], X[NP * 3], bad[NF * NP * 2];
    double Ro[NF * 9], To[NF * 3], Zo[NP];
    subsfm_refine_options opts;
    subsfm_refine_report rep;
    size_t sz = 0, big;
    tu_buffer ws, mis;
    draw_scene(&s, 51, 0, 0.2, 0.5);
    perturb(R, T, X, &s, 52, 2.0, 0.1);
    subsfm_refine_options_init(&opts);
    subsfm_refine_report_init(&rep);
    ck_assert_int_eq(subsfm_refine_workspace_size(&sz, NF, NP, NULL), SUBSFM_OK);
    ws = tu_alloc(sz, 0);
    mis = tu_alloc(sz, 8);
#define SOLVE(x_, R_, T_, X_, opts_, rep_, buf_, size_) \
    subsfm_refine_solve(Ro, To, Zo, NULL, NULL, rep_, NULL, x_, R_, T_, NULL, X_, NULL, NF, NP, opts_, buf_, size_)
    /* workspace query */
    ck_assert_int_eq(subsfm_refine_workspace_size(NULL, NF, NP, NULL), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_refine_workspace_size(&big, 1, NP, NULL), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_refine_workspace_size(&big, NF, 0, NULL), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_refine_workspace_size(&big, 2, 4, NULL), SUBSFM_ERR_BAD_SIZE); /* 16 residuals < 17 unknowns */
    ck_assert_int_eq(subsfm_refine_workspace_size(&big, 2, 5, NULL), SUBSFM_OK);
    /* the int index limits are counts out of range (issue 15), not byte counts */
    ck_assert_int_eq(subsfm_refine_workspace_size(&big, 1 << 30, 1000, NULL), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_refine_workspace_size(&big, 2000, 2000000, NULL), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_refine_workspace_size(&big, 4, 100000001, NULL), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_refine_solve(Ro, To, Zo, NULL, NULL, NULL, NULL, s.x, R, T, NULL, X, NULL, 2000, 2000000,
                                         NULL, ws.ptr, sz), SUBSFM_ERR_BAD_SIZE);
    /* NULL pointers */
    ck_assert_int_eq(SOLVE(NULL, R, T, X, NULL, NULL, ws.ptr, sz), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(SOLVE(s.x, NULL, T, X, NULL, NULL, ws.ptr, sz), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(SOLVE(s.x, R, NULL, X, NULL, NULL, ws.ptr, sz), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(SOLVE(s.x, R, T, NULL, NULL, NULL, ws.ptr, sz), SUBSFM_ERR_NULL_POINTER); /* no X, no Z */
    ck_assert_int_eq(SOLVE(s.x, R, T, X, NULL, NULL, NULL, sz), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_refine_solve(NULL, To, Zo, NULL, NULL, NULL, NULL, s.x, R, T, NULL, X, NULL, NF, NP,
                                         NULL, ws.ptr, sz), SUBSFM_ERR_NULL_POINTER);
    /* sizes */
    ck_assert_int_eq(subsfm_refine_solve(Ro, To, Zo, NULL, NULL, NULL, NULL, s.x, R, T, NULL, X, NULL, 1, NP,
                                         NULL, ws.ptr, sz), SUBSFM_ERR_BAD_SIZE);
    /* options and struct sizes */
    opts.max_iterations = -1;
    ck_assert_int_eq(SOLVE(s.x, R, T, X, &opts, NULL, ws.ptr, sz), SUBSFM_ERR_BAD_OPTION);
    subsfm_refine_options_init(&opts);
    opts.loss = 3;
    ck_assert_int_eq(SOLVE(s.x, R, T, X, &opts, NULL, ws.ptr, sz), SUBSFM_ERR_BAD_OPTION);
    subsfm_refine_options_init(&opts);
    opts.loss_scale_px = 0.0;
    ck_assert_int_eq(SOLVE(s.x, R, T, X, &opts, NULL, ws.ptr, sz), SUBSFM_ERR_BAD_OPTION);
    subsfm_refine_options_init(&opts);
    opts.function_tolerance = NAN;
    ck_assert_int_eq(SOLVE(s.x, R, T, X, &opts, NULL, ws.ptr, sz), SUBSFM_ERR_BAD_OPTION);
    subsfm_refine_options_init(&opts);
    opts.planar = 2;
    ck_assert_int_eq(SOLVE(s.x, R, T, X, &opts, NULL, ws.ptr, sz), SUBSFM_ERR_BAD_OPTION);
    subsfm_refine_options_init(&opts);
    opts.struct_size = sizeof opts + 8;
    ck_assert_int_eq(SOLVE(s.x, R, T, X, &opts, NULL, ws.ptr, sz), SUBSFM_ERR_BAD_STRUCT_SIZE);
    ck_assert_int_eq(subsfm_refine_workspace_size(&big, NF, NP, &opts), SUBSFM_ERR_BAD_STRUCT_SIZE);
    opts.struct_size = 4;
    ck_assert_int_eq(SOLVE(s.x, R, T, X, &opts, NULL, ws.ptr, sz), SUBSFM_ERR_BAD_STRUCT_SIZE);
    subsfm_refine_options_init(&opts);
    rep.struct_size = 3;
    ck_assert_int_eq(SOLVE(s.x, R, T, X, NULL, &rep, ws.ptr, sz), SUBSFM_ERR_BAD_STRUCT_SIZE);
    subsfm_refine_report_init(&rep);
    /* workspace one byte short, misaligned */
    ck_assert_int_eq(SOLVE(s.x, R, T, X, NULL, NULL, ws.ptr, sz - 1), SUBSFM_ERR_WORKSPACE_TOO_SMALL);
    ck_assert_int_eq(SOLVE(s.x, R, T, X, NULL, NULL, mis.ptr, sz), SUBSFM_ERR_WORKSPACE_MISALIGNED);
    /* non-finite input */
    memcpy(bad, s.x, sizeof bad);
    bad[77] = NAN;
    ck_assert_int_eq(SOLVE(bad, R, T, X, NULL, NULL, ws.ptr, sz), SUBSFM_ERR_NONFINITE);
    {
        double Xb[NP * 3], Tb[NF * 3];
        memcpy(Xb, X, sizeof Xb);
        Xb[5] = INFINITY;
        ck_assert_int_eq(SOLVE(s.x, R, T, Xb, NULL, NULL, ws.ptr, sz), SUBSFM_ERR_NONFINITE);
        /* a point behind the cameras */
        memcpy(Xb, X, sizeof Xb);
        Xb[3 * 4 + 2] = -Xb[3 * 4 + 2];
        ck_assert_int_eq(SOLVE(s.x, R, T, Xb, NULL, NULL, ws.ptr, sz), SUBSFM_ERR_POINT_AT_INFINITY);
        /* no translation: no scale to fix */
        memset(Tb, 0, sizeof Tb);
        ck_assert_int_eq(SOLVE(s.x, R, Tb, X, NULL, NULL, ws.ptr, sz), SUBSFM_ERR_DEGENERATE);
    }
    {
        /* planar with a zero start normal */
        double zero_n[3] = { 0, 0, 0 };
        size_t psz;
        tu_buffer pws;
        opts.planar = 1;
        ck_assert_int_eq(subsfm_refine_workspace_size(&psz, NF, NP, &opts), SUBSFM_OK);
        pws = tu_alloc(psz, 0);
        ck_assert_int_eq(subsfm_refine_solve(Ro, To, Zo, NULL, NULL, NULL, NULL, s.x, R, T, NULL, X, zero_n, NF,
                                             NP, &opts, pws.ptr, psz), SUBSFM_ERR_DEGENERATE);
        tu_free(&pws);
        subsfm_refine_options_init(&opts);
    }
    /* iteration limit: the best iterate so far, with NOT_CONVERGED */
    opts.max_iterations = 1;
    ck_assert_int_eq(SOLVE(s.x, R, T, X, &opts, &rep, ws.ptr, sz), SUBSFM_NOT_CONVERGED);
    ck_assert_int_eq(rep.iterations, 1);
    ck_assert_int_eq(rep.termination, SUBSFM_REFINE_STOP_MAX_ITERATIONS);
    ck_assert_double_lt(rep.final_cost, rep.initial_cost);
    opts.max_iterations = 0;
    ck_assert_int_eq(SOLVE(s.x, R, T, X, &opts, &rep, ws.ptr, sz), SUBSFM_NOT_CONVERGED);
    ck_assert(rep.final_cost == rep.initial_cost);
    ck_assert_int_eq(rep.iterations, 0);
    subsfm_refine_options_init(&opts);
    ck_assert_int_eq(SOLVE(s.x, R, T, X, &opts, &rep, ws.ptr, sz), SUBSFM_OK);
    ck_assert_int_ge(rep.termination, SUBSFM_REFINE_STOP_COST);
    ck_assert_int_ne(rep.termination, SUBSFM_REFINE_STOP_MAX_ITERATIONS);
    ck_assert_int_le(rep.termination, SUBSFM_REFINE_STOP_UNCERTAINTY);
#undef SOLVE
    tu_free(&ws);
    tu_free(&mis);
}
END_TEST

/* Errors leave the outputs untouched; a solve touches neither the inputs nor
 * the caller's memory past the workspace, and allocates nothing. */
START_TEST(calibrated_memory_contract)
{
    scene s;
    double R[NF * 9], T[NF * 3], X[NP * 3], R0[NF * 9], T0[NF * 3], X0[NP * 3], x0[NF * NP * 2];
    double Ro[NF * 9], To[NF * 3], Zo[NP], Xo[NP * 3], no[3], hist[102];
    subsfm_refine_report rep;
    size_t sz, k;
    tu_buffer ws;
    unsigned char *guard;
    long allocations;
    int st;
    draw_scene(&s, 61, 0, 0.2, 1.0);
    perturb(R, T, X, &s, 62, 2.0, 0.1);
    memcpy(R0, R, sizeof R); memcpy(T0, T, sizeof T); memcpy(X0, X, sizeof X); memcpy(x0, s.x, sizeof x0);
    ck_assert_int_eq(subsfm_refine_workspace_size(&sz, NF, NP, NULL), SUBSFM_OK);
    ws = tu_alloc(sz + 64, 0);
    guard = (unsigned char *)ws.ptr + sz;
    memset(guard, 0xA5, 64);
    for (k = 0; k < NF * 9; ++k) Ro[k] = -7.0;
    for (k = 0; k < NP; ++k) Zo[k] = -7.0;
    /* an error leaves the outputs untouched */
    ck_assert_int_eq(subsfm_refine_solve(Ro, To, Zo, Xo, no, NULL, NULL, s.x, R, T, NULL, X, NULL, NF, NP, NULL,
                                         ws.ptr, sz - 1), SUBSFM_ERR_WORKSPACE_TOO_SMALL);
    for (k = 0; k < NF * 9; ++k) ck_assert(Ro[k] == -7.0);
    for (k = 0; k < NP; ++k) ck_assert(Zo[k] == -7.0);
    for (k = 0; k < 102; ++k) hist[k] = -1.0;
    subsfm_refine_report_init(&rep);
    /* warm-up (OpenBLAS may set itself up on first use), then count */
    st = subsfm_refine_solve(Ro, To, Zo, Xo, no, &rep, hist, s.x, R, T, NULL, X, NULL, NF, NP, NULL, ws.ptr, sz);
    ck_assert_int_eq(st, SUBSFM_OK);
#ifndef SUBSFM_ASAN
    ac_reset();
    st = subsfm_refine_solve(Ro, To, Zo, Xo, no, &rep, hist, s.x, R, T, NULL, X, NULL, NF, NP, NULL, ws.ptr, sz);
    allocations = ac_count();
    ck_assert_int_eq(st, SUBSFM_OK);
    ck_assert_int_eq(allocations, 0);
#else
    (void)allocations;
#endif
    for (k = 0; k < 64; ++k) ck_assert_int_eq(guard[k], 0xA5);
    {
        /* the planar path (start normal from the eigen-decomposition) allocates nothing either */
        subsfm_refine_options po;
        size_t psz;
        tu_buffer pws;
        subsfm_refine_options_init(&po);
        po.planar = 1;
        ck_assert_int_eq(subsfm_refine_workspace_size(&psz, NF, NP, &po), SUBSFM_OK);
        pws = tu_alloc(psz, 0);
        st = subsfm_refine_solve(Ro, To, Zo, Xo, no, NULL, NULL, s.x, R, T, NULL, X, NULL, NF, NP, &po, pws.ptr, psz);
        ck_assert_int_ge(st, 0);
#ifndef SUBSFM_ASAN
        ac_reset();
        st = subsfm_refine_solve(Ro, To, Zo, Xo, no, NULL, NULL, s.x, R, T, NULL, X, NULL, NF, NP, &po, pws.ptr, psz);
        allocations = ac_count();
        ck_assert_int_ge(st, 0);
        ck_assert_int_eq(allocations, 0);
#endif
        ck_assert_double_eq_tol(sf_norm3(no), 1.0, 1e-12);
        tu_free(&pws);
        st = subsfm_refine_solve(Ro, To, Zo, Xo, no, &rep, hist, s.x, R, T, NULL, X, NULL, NF, NP, NULL, ws.ptr, sz);
        ck_assert_int_eq(st, SUBSFM_OK);
    }
    ck_assert(memcmp(R, R0, sizeof R) == 0 && memcmp(T, T0, sizeof T) == 0 && memcmp(X, X0, sizeof X) == 0);
    ck_assert(memcmp(s.x, x0, sizeof x0) == 0);
    /* history entries past the iterations are not written */
    ck_assert(hist[rep.iterations + 1] == -1.0);
    /* the general solve writes a zero normal */
    ck_assert(no[0] == 0.0 && no[1] == 0.0 && no[2] == 0.0);
    /* deterministic */
    {
        double Ro2[NF * 9];
        ck_assert_int_eq(subsfm_refine_solve(Ro2, To, Zo, Xo, no, NULL, NULL, s.x, R, T, NULL, X, NULL, NF, NP,
                                             NULL, ws.ptr, sz), SUBSFM_OK);
        ck_assert(memcmp(Ro, Ro2, sizeof Ro) == 0);
    }
    tu_free(&ws);
}
END_TEST

/* ---- missing observations (subsfm_refine_solve_visible) --------------------- */

/* A mask with about `fraction` of the observations of frames 1.. missing,
 * repaired so that the rules of the header hold (each point in some frame
 * i >= 1, each such frame with >= 3 points). */
static void draw_mask(unsigned char *vis, uint64_t seed, double fraction)
{
    sf_rng g;
    int i, p, seen;
    sf_rng_seed(&g, seed);
    for (p = 0; p < NP; ++p) vis[p] = 1;
    for (i = 1; i < NF; ++i)
        for (p = 0; p < NP; ++p) vis[i * NP + p] = sf_rng_uniform(&g) >= fraction;
    for (p = 0; p < NP; ++p) {
        for (seen = 0, i = 1; i < NF; ++i) seen += vis[i * NP + p];
        if (!seen) vis[(1 + p % (NF - 1)) * NP + p] = 1;
    }
    for (i = 1; i < NF; ++i) {
        for (seen = 0, p = 0; p < NP; ++p) seen += vis[i * NP + p];
        for (p = 0; seen < 3; ++p)
            if (!vis[i * NP + p]) { vis[i * NP + p] = 1; ++seen; }
    }
}

static int count_observed(const unsigned char *vis)
{
    int k, n = 0;
    for (k = 0; k < NF * NP; ++k) n += vis[k];
    return n;
}

/* x with every unobserved entry replaced by `fill`. */
static void fill_unobserved(double *xm, const double *x, const unsigned char *vis, double fill)
{
    int k;
    for (k = 0; k < NF * NP; ++k) {
        xm[2 * k] = vis[k] ? x[2 * k] : fill;
        xm[2 * k + 1] = vis[k] ? x[2 * k + 1] : -fill;
    }
}

static int solve_visible(calib_out *o, const double *x, const unsigned char *vis, const double *R,
                         const double *T, const double *X, const subsfm_refine_options *opts)
{
    size_t sz = 0;
    tu_buffer ws;
    ck_assert_int_eq(subsfm_refine_workspace_size(&sz, NF, NP, opts), SUBSFM_OK);
    ws = tu_alloc(sz, 0);
    subsfm_refine_report_init(&o->rep);
    o->status = subsfm_refine_solve_visible(o->R, o->T, o->Z, o->X, o->n, &o->rep, o->hist, x, vis, R, T,
                                            NULL, X, NULL, NF, NP, opts, ws.ptr, sz);
    tu_free(&ws);
    return o->status;
}

/* sum over the observed entries of the squared residuals of the outputs. */
static double observed_cost(const calib_out *o, const double *x, const unsigned char *vis)
{
    double c = 0.0;
    int i, p, a;
    for (i = 0; i < NF; ++i)
        for (p = 0; p < NP; ++p) {
            double d[3], Y[3];
            int k = i * NP + p;
            if (!vis[k]) continue;
            for (a = 0; a < 3; ++a) d[a] = o->X[3 * p + a] - o->T[3 * i + a];
            sf_mat3_apply(Y, o->R + 9 * i, d);
            c += pow(Y[0] / Y[2] - x[2 * k], 2) + pow(Y[1] / Y[2] - x[2 * k + 1], 2);
        }
    return c;
}

START_TEST(visible_noise_free_reaches_machine_precision)
{
    static const int planar_of[2] = { 0, 1 };
    int t;
    for (t = 0; t < 2; ++t) {
        scene s;
        unsigned char vis[NF * NP];
        double R[NF * 9], T[NF * 3], X[NP * 3], xm[NF * NP * 2], scale;
        subsfm_refine_options opts;
        calib_out o;
        int k, nobs;
        subsfm_refine_options_init(&opts);
        opts.planar = planar_of[t];
        draw_scene(&s, 71 + t, opts.planar, 0.15, 0.0);
        perturb(R, T, X, &s, 72 + t, 2.0, 0.1);
        if (opts.planar) /* the start centres in the true plane, as the planar test does */
            for (k = 1; k < NF; ++k) {
                double dn = sf_dot3(T + 3 * k, s.n);
                int a;
                for (a = 0; a < 3; ++a) T[3 * k + a] -= dn * s.n[a];
            }
        draw_mask(vis, 73 + t, 0.3);
        nobs = count_observed(vis);
        ck_assert_int_le(nobs, NP + (int)(0.75 * (NF - 1) * NP)); /* about 30% of frames 1.. missing */
        ck_assert_int_ge(nobs, NP + (int)(0.6 * (NF - 1) * NP));
        fill_unobserved(xm, s.x, vis, NAN);
        ck_assert_int_eq(solve_visible(&o, xm, vis, R, T, X, &opts), SUBSFM_OK);
        ck_assert_double_gt(o.rep.initial_cost, 1e-6);
        ck_assert_double_lt(sqrt(o.rep.final_cost / (2.0 * nobs)), 1e-14);
        ck_assert_double_lt(rotation_error_deg(s.R, o.R, NF), 1e-9);
        ck_assert_double_lt(angle_deg(s.T + 3, o.T + 3, 3 * (NF - 1)), 1e-9);
        scale = o.Z[0] / s.Z[0];
        for (k = 0; k < NP; ++k) ck_assert_double_eq_tol(o.Z[k], scale * s.Z[k], 1e-9 * s.Z[k]);
        /* the reported cost is the observed entries' */
        ck_assert_double_eq_tol(observed_cost(&o, s.x, vis), o.rep.final_cost, 1e-20);
    }
}
END_TEST

/* Unobserved entries are never read: NaN, huge or the true values there give
 * the same bits; with noise the masked solve is as accurate as the dense one
 * within the information it loses, and its cost is the observed entries'. */
START_TEST(visible_ignores_unobserved_entries)
{
    scene s;
    unsigned char vis[NF * NP];
    double R[NF * 9], T[NF * 3], X[NP * 3], xm[NF * NP * 2];
    calib_out a, b, c, dense;
    double err_masked, err_dense;
    draw_scene(&s, 81, 0, 0.2, 1.0);
    perturb(R, T, X, &s, 82, 2.0, 0.1);
    draw_mask(vis, 83, 0.3);
    ck_assert_int_eq(solve_visible(&a, s.x, vis, R, T, X, NULL), SUBSFM_OK);
    fill_unobserved(xm, s.x, vis, NAN);
    ck_assert_int_eq(solve_visible(&b, xm, vis, R, T, X, NULL), SUBSFM_OK);
    fill_unobserved(xm, s.x, vis, 1e300);
    ck_assert_int_eq(solve_visible(&c, xm, vis, R, T, X, NULL), SUBSFM_OK);
    ck_assert(memcmp(a.R, b.R, sizeof a.R) == 0 && memcmp(a.T, b.T, sizeof a.T) == 0);
    ck_assert(memcmp(a.X, b.X, sizeof a.X) == 0 && memcmp(a.R, c.R, sizeof a.R) == 0);
    ck_assert(memcmp(a.X, c.X, sizeof a.X) == 0);
    ck_assert(a.rep.final_cost == b.rep.final_cost && a.rep.iterations == c.rep.iterations);
    ck_assert_double_eq_tol(observed_cost(&a, s.x, vis), a.rep.final_cost, 1e-12 * a.rep.final_cost);
    /* at 1 px the observed residual is about the noise: sqrt(cost / (2 n_obs - unknowns)) ~ 1 px */
    {
        double sigma = sqrt(a.rep.final_cost / (2.0 * count_observed(vis) - (6 * NF - 7 + 3 * NP))) * FOCAL;
        ck_assert_double_gt(sigma, 0.6);
        ck_assert_double_lt(sigma, 1.5);
    }
    ck_assert_int_eq(solve_calibrated(&dense, s.x, R, T, X, NULL, NULL), SUBSFM_OK);
    err_masked = rotation_error_deg(s.R, a.R, NF);
    err_dense = rotation_error_deg(s.R, dense.R, NF);
    ck_assert_double_lt(err_dense, 0.2);
    ck_assert_double_lt(err_masked, 2.0 * err_dense); /* 30% fewer moving-frame observations: 1.44x here */
    ck_assert(memcmp(a.R, dense.R, sizeof a.R) != 0);  /* the mask did act */
}
END_TEST

/* An all-ones mask is the dense solve, bit for bit (one implementation). */
START_TEST(visible_all_ones_is_dense)
{
    static const int planar_of[2] = { 0, 1 };
    int t;
    for (t = 0; t < 2; ++t) {
        scene s;
        unsigned char vis[NF * NP];
        double R[NF * 9], T[NF * 3], X[NP * 3];
        subsfm_refine_options opts;
        calib_out a, b;
        subsfm_refine_options_init(&opts);
        opts.planar = planar_of[t];
        opts.loss = SUBSFM_LOSS_HUBER;
        opts.focal_px = FOCAL;
        draw_scene(&s, 91 + t, opts.planar, 0.2, 1.0);
        perturb(R, T, X, &s, 92 + t, 2.0, 0.1);
        memset(vis, 1, sizeof vis);
        ck_assert_int_ge(solve_visible(&a, s.x, vis, R, T, X, &opts), 0);
        ck_assert_int_ge(solve_calibrated(&b, s.x, R, T, X, NULL, &opts), 0);
        ck_assert_int_eq(a.status, b.status);
        ck_assert(memcmp(a.R, b.R, sizeof a.R) == 0 && memcmp(a.T, b.T, sizeof a.T) == 0);
        ck_assert(memcmp(a.X, b.X, sizeof a.X) == 0 && memcmp(a.n, b.n, sizeof a.n) == 0);
        ck_assert(memcmp(a.hist, b.hist, (size_t)(a.rep.iterations + 1) * sizeof(double)) == 0);
        ck_assert(a.rep.final_cost == b.rep.final_cost && a.rep.iterations == b.rep.iterations);
    }
}
END_TEST

/* An unobserved point may be behind that camera; an observed one may not. */
START_TEST(visible_unobserved_point_behind_camera)
{
    scene s;
    unsigned char vis[NF * NP];
    double R[NF * 9], T[NF * 3], X[NP * 3], Xb[NP * 3], zc = 0.0;
    calib_out o;
    int i, a, c = 1, behind = 0, seen = 0;
    draw_scene(&s, 101, 0, 0.2, 0.0);
    perturb(R, T, X, &s, 102, 0.5, 0.01);
    for (i = 1; i < NF; ++i)
        if (T[3 * i + 2] > T[3 * c + 2]) c = i;
    /* point 5 on its frame-0 ray, between frame 0 and the most forward camera */
    memcpy(Xb, X, sizeof Xb);
    zc = 0.5 * T[3 * c + 2];
    ck_assert_double_gt(zc, 1.0);
    for (a = 0; a < 3; ++a) Xb[15 + a] = zc * (a < 2 ? s.x[10 + a] : 1.0);
    memset(vis, 1, sizeof vis);
    for (i = 1; i < NF; ++i) {
        double d[3], Y[3];
        for (a = 0; a < 3; ++a) d[a] = Xb[15 + a] - T[3 * i + a];
        sf_mat3_apply(Y, R + 9 * i, d);
        if (Y[2] <= 0.0) { vis[i * NP + 5] = 0; ++behind; } else ++seen;
    }
    ck_assert_int_ge(behind, 1);
    ck_assert_int_ge(seen, 1);
    ck_assert_int_eq(vis[c * NP + 5], 0);
    ck_assert_int_eq(solve_visible(&o, s.x, NULL, R, T, Xb, NULL), SUBSFM_ERR_POINT_AT_INFINITY);
    ck_assert_int_eq(solve_visible(&o, s.x, vis, R, T, Xb, NULL), SUBSFM_OK);
    /* the point returns to its true place (noise-free), now in front of every camera */
    ck_assert_double_lt(sqrt(o.rep.final_cost / (2.0 * count_observed(vis))), 1e-14);
    ck_assert_double_eq_tol(o.Z[5] / o.Z[0], s.Z[5] / s.Z[0], 1e-9);
}
END_TEST

/* A masked solve allocates nothing, stays inside its workspace and leaves the
 * mask and x (NaN entries included) as they were. */
START_TEST(visible_memory_contract)
{
    scene s;
    unsigned char vis[NF * NP], vis0[NF * NP], *guard;
    double R[NF * 9], T[NF * 3], X[NP * 3], xm[NF * NP * 2], xm0[NF * NP * 2];
    double Ro[NF * 9], To[NF * 3], Zo[NP];
    size_t sz, k;
    tu_buffer ws;
    long allocations;
    int st;
    draw_scene(&s, 121, 0, 0.2, 1.0);
    perturb(R, T, X, &s, 122, 2.0, 0.1);
    draw_mask(vis, 123, 0.3);
    fill_unobserved(xm, s.x, vis, NAN);
    memcpy(vis0, vis, sizeof vis);
    memcpy(xm0, xm, sizeof xm);
    ck_assert_int_eq(subsfm_refine_workspace_size(&sz, NF, NP, NULL), SUBSFM_OK);
    ws = tu_alloc(sz + 64, 0);
    guard = (unsigned char *)ws.ptr + sz;
    memset(guard, 0xA5, 64);
    st = subsfm_refine_solve_visible(Ro, To, Zo, NULL, NULL, NULL, NULL, xm, vis, R, T, NULL, X, NULL, NF,
                                     NP, NULL, ws.ptr, sz);
    ck_assert_int_eq(st, SUBSFM_OK);
#ifndef SUBSFM_ASAN
    ac_reset();
    st = subsfm_refine_solve_visible(Ro, To, Zo, NULL, NULL, NULL, NULL, xm, vis, R, T, NULL, X, NULL, NF,
                                     NP, NULL, ws.ptr, sz);
    allocations = ac_count();
    ck_assert_int_eq(st, SUBSFM_OK);
    ck_assert_int_eq(allocations, 0);
#else
    (void)allocations;
#endif
    for (k = 0; k < 64; ++k) ck_assert_int_eq(guard[k], 0xA5);
    ck_assert(memcmp(vis, vis0, sizeof vis) == 0);
    ck_assert(memcmp(xm, xm0, sizeof xm) == 0); /* bytes: the NaN entries too */
    for (k = 0; k < NF * 9; ++k) ck_assert(isfinite(Ro[k]));
    tu_free(&ws);
}
END_TEST

START_TEST(visible_bad_masks)
{
    scene s;
    unsigned char vis[NF * NP];
    double R[NF * 9], T[NF * 3], X[NP * 3], xm[NF * NP * 2], Ro[NF * 9], To[NF * 3], Zo[NP];
    size_t sz;
    tu_buffer ws;
    int i, p;
    draw_scene(&s, 111, 0, 0.2, 0.5);
    perturb(R, T, X, &s, 112, 2.0, 0.1);
    ck_assert_int_eq(subsfm_refine_workspace_size(&sz, NF, NP, NULL), SUBSFM_OK);
    ws = tu_alloc(sz, 0);
    for (i = 0; i < NF * 9; ++i) Ro[i] = -7.0;
#define SOLVE_V(x_, v_) \
    subsfm_refine_solve_visible(Ro, To, Zo, NULL, NULL, NULL, NULL, x_, v_, R, T, NULL, X, NULL, NF, NP, NULL, \
                                ws.ptr, sz)
    memset(vis, 1, sizeof vis);
    ck_assert_int_eq(SOLVE_V(s.x, NULL), SUBSFM_OK);
    ck_assert_int_eq(SOLVE_V(s.x, vis), SUBSFM_OK);
    for (i = 0; i < NF * 9; ++i) Ro[i] = -7.0;
    /* frame 0 must see every point */
    vis[4] = 0;
    ck_assert_int_eq(SOLVE_V(s.x, vis), SUBSFM_ERR_BAD_OPTION);
    vis[4] = 1;
    /* entries are 0 or 1 */
    vis[3 * NP + 2] = 2;
    ck_assert_int_eq(SOLVE_V(s.x, vis), SUBSFM_ERR_BAD_OPTION);
    /* a bad value is BAD_OPTION even with a frame short of points before it */
    for (p = 0; p < NP; ++p) vis[NP + p] = 0;
    ck_assert_int_eq(SOLVE_V(s.x, vis), SUBSFM_ERR_BAD_OPTION);
    memset(vis, 1, sizeof vis);
    vis[2] = 255;
    ck_assert_int_eq(SOLVE_V(s.x, vis), SUBSFM_ERR_BAD_OPTION);
    vis[2] = 1;
    /* a point seen only in frame 0 */
    for (i = 1; i < NF; ++i) vis[i * NP + 7] = 0;
    ck_assert_int_eq(SOLVE_V(s.x, vis), SUBSFM_ERR_DEGENERATE);
    vis[5 * NP + 7] = 1;
    ck_assert_int_eq(SOLVE_V(s.x, vis), SUBSFM_OK);
    for (i = 0; i < NF * 9; ++i) Ro[i] = -7.0;
    /* a frame that sees 2 points; 3 are enough */
    memset(vis, 1, sizeof vis);
    for (p = 2; p < NP; ++p) vis[6 * NP + p] = 0;
    ck_assert_int_eq(SOLVE_V(s.x, vis), SUBSFM_ERR_DEGENERATE);
    vis[6 * NP + 2] = 1;
    ck_assert_int_ge(SOLVE_V(s.x, vis), 0);
    for (i = 0; i < NF * 9; ++i) Ro[i] = -7.0;
    /* every rule per frame and point met, yet 2 * 41 residuals < 101 unknowns */
    memset(vis + NP, 0, (NF - 1) * NP);
    for (i = 1; i < NF; ++i)
        for (p = 0; p < 3; ++p) vis[i * NP + (3 * (i - 1) + p) % NP] = 1;
    ck_assert_int_eq(count_observed(vis), 41);
    ck_assert_int_eq(SOLVE_V(s.x, vis), SUBSFM_ERR_BAD_SIZE);
    /* NaN in an observed entry is still refused; in an unobserved one it is not read */
    draw_mask(vis, 113, 0.3);
    fill_unobserved(xm, s.x, vis, NAN);
    ck_assert_int_ge(SOLVE_V(xm, vis), 0);
    for (i = 0; i < NF * 9; ++i) Ro[i] = -7.0;
    for (p = 0; vis[NP + p]; ++p) {}
    xm[2 * (NP + p)] = 0.0; /* a masked entry made finite does not matter, */
    for (p = 0; !vis[2 * NP + p]; ++p) {}
    xm[2 * (2 * NP + p) + 1] = NAN; /* an observed NaN does */
    ck_assert_int_eq(SOLVE_V(xm, vis), SUBSFM_ERR_NONFINITE);
    /* errors left the outputs untouched */
    for (i = 0; i < NF * 9; ++i) ck_assert(Ro[i] == -7.0);
#undef SOLVE_V
    tu_free(&ws);
}
END_TEST

/* ---- projective ------------------------------------------------------------ */


static double norm_of(const double *v, int n, int stride)
{
    double s2 = 0.0;
    int k;
    for (k = 0; k < n; ++k) s2 += v[k * stride] * v[k * stride];
    return sqrt(s2);
}

START_TEST(projective_noise_free_reaches_machine_precision)
{
    pscene s;
    double P[PM * 12], X[4 * PN];
    proj_out o;
    int i, j;
    draw_projective(&s, 71, 0.0);
    perturb_projective(P, X, &s, 72, 2e-3);
    ck_assert_int_eq(solve_projective(&o, s.u, P, X, NULL), SUBSFM_OK);
    ck_assert_double_gt(o.rep.initial_cost, 1.0);
    ck_assert_double_lt(rms(o.rep.final_cost, PM, PN), 1e-10); /* pixels */
    /* P_0 held exactly; every P_i and X_j keeps its start norm */
    ck_assert(memcmp(o.P, P, 12 * sizeof(double)) == 0);
    for (i = 1; i < PM; ++i) ck_assert_double_eq_tol(norm_of(o.P + 12 * i, 12, 1), norm_of(P + 12 * i, 12, 1), 1e-12 * norm_of(P + 12 * i, 12, 1));
    for (j = 0; j < PN; ++j) ck_assert_double_eq_tol(norm_of(o.X + j, 4, PN), norm_of(X + j, 4, PN), 1e-12 * norm_of(X + j, 4, PN));
    for (i = 0; i < o.rep.iterations; ++i) ck_assert(o.hist[i + 1] <= o.hist[i]);
}
END_TEST

START_TEST(projective_jacobians_match_finite_differences)
{
    pscene s;
    double P[PM * 12], X[4 * PN], *J, *rp, *rm, *delta, worst = 0.0, scale = 0.0;
    int nu = 0, rows = 2 * PM * PN, j, k;
    size_t sz;
    tu_buffer ws;
    draw_projective(&s, 81, 1.0);
    perturb_projective(P, X, &s, 82, 1e-2);
    ck_assert_int_eq(subsfm_refine_projective_workspace_size(&sz, PM, PN, NULL), SUBSFM_OK);
    ws = tu_alloc(sz, 0);
    ck_assert_int_eq(sf_refine_projective_probe(NULL, NULL, &nu, NULL, s.u, P, X, PM, PN, ws.ptr, sz), SUBSFM_OK);
    ck_assert_int_eq(nu, 11 * PM - 15 + 3 * PN);
    J = malloc(sizeof(double) * rows * nu);
    rp = malloc(sizeof(double) * rows);
    rm = malloc(sizeof(double) * rows);
    delta = calloc((size_t)nu, sizeof(double));
    ck_assert_int_eq(sf_refine_projective_probe(rp, J, &nu, NULL, s.u, P, X, PM, PN, ws.ptr, sz), SUBSFM_OK);
    for (k = 0; k < rows * nu; ++k) scale = fmax(scale, fabs(J[k]));
    for (j = 0; j < nu; ++j) {
        /* tangent steps of ~3e-8 relative to the norms (the solver works on each
         * P_i and X_j scaled by a power of two to a largest entry in [0.5, 1)) */
        double h = 3e-8;
        delta[j] = h;
        ck_assert_int_eq(sf_refine_projective_probe(rp, NULL, &nu, delta, s.u, P, X, PM, PN, ws.ptr, sz), SUBSFM_OK);
        delta[j] = -h;
        ck_assert_int_eq(sf_refine_projective_probe(rm, NULL, &nu, delta, s.u, P, X, PM, PN, ws.ptr, sz), SUBSFM_OK);
        delta[j] = 0.0;
        for (k = 0; k < rows; ++k) {
            double fd = (rp[k] - rm[k]) / (2.0 * h), d = fabs(fd - J[k * nu + j]);
            /* columns have very different scales (cameras ~1e-3, points ~1e2): compare per column */
            worst = fmax(worst, d / fmax(1e-300, norm_of(J + j, rows, nu)));
        }
    }
    ck_assert_double_lt(worst, 1e-6);
    ck_assert_double_gt(scale, 0.0);
    free(J); free(rp); free(rm); free(delta);
    tu_free(&ws);
}
END_TEST

/* From the truth with pixel noise: the minimum lies below the truth's cost,
 * and sigma-hat = sqrt(F / d) of paper 001 (41), d = 2mn - 3n - 11m + 15,
 * estimates the noise. */
START_TEST(projective_noisy_estimates_sigma)
{
    double sum = 0.0;
    int t;
    for (t = 0; t < 8; ++t) {
        pscene s;
        proj_out o;
        double d = 2.0 * PM * PN - 3.0 * PN - 11.0 * PM + 15.0;
        draw_projective(&s, 90 + t, 1.0);
        ck_assert_int_eq(solve_projective(&o, s.u, s.P, s.X, NULL), SUBSFM_OK);
        ck_assert_double_lt(o.rep.final_cost, o.rep.initial_cost);
        sum += o.rep.final_cost / d;
    }
    ck_assert_double_gt(sqrt(sum / 8), 0.85);
    ck_assert_double_lt(sqrt(sum / 8), 1.15);
}
END_TEST

START_TEST(projective_every_status)
{
    pscene s;
    double P[PM * 12], X[4 * PN], Po[PM * 12], Xo[4 * PN], bad[PM * 12], badX[4 * PN], u0[PM * PN * 2];
    size_t sz, big;
    tu_buffer ws, mis;
    subsfm_refine_options opts;
    subsfm_refine_report rep;
    long allocations;
    int st, k;
    draw_projective(&s, 101, 0.5);
    perturb_projective(P, X, &s, 102, 1e-3);
    memcpy(u0, s.u, sizeof u0);
    ck_assert_int_eq(subsfm_refine_projective_workspace_size(&sz, PM, PN, NULL), SUBSFM_OK);
    ws = tu_alloc(sz, 0);
    mis = tu_alloc(sz, 8);
    subsfm_refine_options_init(&opts);
    subsfm_refine_report_init(&rep);
#define PSOLVE(u_, P_, X_, opts_, buf_, size_) \
    subsfm_refine_projective_solve(Po, Xo, &rep, NULL, u_, P_, X_, PM, PN, opts_, buf_, size_)
    ck_assert_int_eq(subsfm_refine_projective_workspace_size(NULL, PM, PN, NULL), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_refine_projective_workspace_size(&big, 1, PN, NULL), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_refine_projective_workspace_size(&big, 2, 6, NULL), SUBSFM_ERR_BAD_SIZE); /* 24 < 25 */
    ck_assert_int_eq(subsfm_refine_projective_workspace_size(&big, 2, 7, NULL), SUBSFM_OK);
    ck_assert_int_eq(subsfm_refine_projective_workspace_size(&big, 1 << 20, 1000, NULL), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_refine_projective_workspace_size(&big, 2000, 2000000, NULL), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_refine_projective_solve(Po, Xo, NULL, NULL, s.u, P, X, 2000, 2000000, NULL, ws.ptr,
                                                    sz), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(PSOLVE(NULL, P, X, NULL, ws.ptr, sz), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(PSOLVE(s.u, NULL, X, NULL, ws.ptr, sz), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(PSOLVE(s.u, P, NULL, NULL, ws.ptr, sz), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(PSOLVE(s.u, P, X, NULL, NULL, sz), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_refine_projective_solve(Po, Xo, NULL, NULL, s.u, P, X, 1, PN, NULL, ws.ptr, sz),
                     SUBSFM_ERR_BAD_SIZE);
    opts.initial_damping = 0.0;
    ck_assert_int_eq(PSOLVE(s.u, P, X, &opts, ws.ptr, sz), SUBSFM_ERR_BAD_OPTION);
    ck_assert_int_eq(subsfm_refine_projective_workspace_size(&big, PM, PN, &opts), SUBSFM_ERR_BAD_OPTION);
    subsfm_refine_options_init(&opts);
    opts.struct_size = 1;
    ck_assert_int_eq(PSOLVE(s.u, P, X, &opts, ws.ptr, sz), SUBSFM_ERR_BAD_STRUCT_SIZE);
    ck_assert_int_eq(subsfm_refine_projective_workspace_size(&big, PM, PN, &opts), SUBSFM_ERR_BAD_STRUCT_SIZE);
    subsfm_refine_options_init(&opts);
    rep.struct_size = sizeof rep + 1;
    ck_assert_int_eq(PSOLVE(s.u, P, X, NULL, ws.ptr, sz), SUBSFM_ERR_BAD_STRUCT_SIZE);
    subsfm_refine_report_init(&rep);
    ck_assert_int_eq(PSOLVE(s.u, P, X, NULL, ws.ptr, sz - 1), SUBSFM_ERR_WORKSPACE_TOO_SMALL);
    ck_assert_int_eq(PSOLVE(s.u, P, X, NULL, mis.ptr, sz), SUBSFM_ERR_WORKSPACE_MISALIGNED);
    memcpy(bad, P, sizeof bad);
    bad[30] = NAN;
    ck_assert_int_eq(PSOLVE(s.u, bad, X, NULL, ws.ptr, sz), SUBSFM_ERR_NONFINITE);
    /* P_0 of rank 2 */
    memcpy(bad, P, sizeof bad);
    for (k = 0; k < 4; ++k) bad[8 + k] = bad[k];
    ck_assert_int_eq(PSOLVE(s.u, bad, X, NULL, ws.ptr, sz), SUBSFM_ERR_DEGENERATE);
    /* cameras 0 and 1 with one centre */
    memcpy(bad, P, sizeof bad);
    for (k = 0; k < 12; ++k) bad[12 + k] = 2.0 * bad[k] + (k % 4 == 0 ? 0.1 : 0.0) * 0.0;
    ck_assert_int_eq(PSOLVE(s.u, bad, X, NULL, ws.ptr, sz), SUBSFM_ERR_DEGENERATE);
    /* a zero point */
    memcpy(badX, X, sizeof badX);
    for (k = 0; k < 4; ++k) badX[k * PN + 3] = 0.0;
    ck_assert_int_eq(PSOLVE(s.u, P, badX, NULL, ws.ptr, sz), SUBSFM_ERR_DEGENERATE);
    /* a point at the centre of camera 0: its image is not defined */
    memcpy(badX, X, sizeof badX);
    for (k = 0; k < 4; ++k) badX[k * PN + 5] = k == 3 ? 1.0 : 0.0;
    ck_assert_int_eq(PSOLVE(s.u, P, badX, NULL, ws.ptr, sz), SUBSFM_ERR_POINT_AT_INFINITY);
    opts.max_iterations = 2;
    ck_assert_int_eq(PSOLVE(s.u, P, X, &opts, ws.ptr, sz), SUBSFM_NOT_CONVERGED);
    subsfm_refine_options_init(&opts);
    opts.loss = SUBSFM_LOSS_HUBER;
    ck_assert_int_eq(PSOLVE(s.u, P, X, &opts, ws.ptr, sz), SUBSFM_OK);
    memcpy(bad, P, sizeof bad);
    memcpy(badX, X, sizeof badX);
#ifndef SUBSFM_ASAN
    ac_reset();
    st = PSOLVE(s.u, P, X, NULL, ws.ptr, sz);
    allocations = ac_count();
    ck_assert_int_eq(st, SUBSFM_OK);
    ck_assert_int_eq(allocations, 0);
#else
    (void)allocations;
    st = PSOLVE(s.u, P, X, NULL, ws.ptr, sz);
    ck_assert_int_eq(st, SUBSFM_OK);
#endif
    ck_assert(memcmp(bad, P, sizeof bad) == 0 && memcmp(badX, X, sizeof badX) == 0 &&
              memcmp(u0, s.u, sizeof u0) == 0);
#undef PSOLVE
    tu_free(&ws);
    tu_free(&mis);
}
END_TEST

static Suite *refine_suite(void)
{
    Suite *s = suite_create("refine");
    TCase *tc = tcase_create("calibrated");
    tcase_set_timeout(tc, 120);
    tcase_add_test(tc, calibrated_noise_free_reaches_machine_precision);
    tcase_add_test(tc, calibrated_planar_noise_free_reaches_machine_precision);
    tcase_add_test(tc, calibrated_start_from_depths);
    tcase_add_test(tc, calibrated_jacobians_match_finite_differences);
    tcase_add_test(tc, robust_loss_resists_corrupted_tracks);
    tcase_add_test(tc, calibrated_every_status);
    tcase_add_test(tc, calibrated_memory_contract);
    tcase_add_test(tc, visible_noise_free_reaches_machine_precision);
    tcase_add_test(tc, visible_ignores_unobserved_entries);
    tcase_add_test(tc, visible_all_ones_is_dense);
    tcase_add_test(tc, visible_unobserved_point_behind_camera);
    tcase_add_test(tc, visible_memory_contract);
    tcase_add_test(tc, visible_bad_masks);
    suite_add_tcase(s, tc);
    tc = tcase_create("projective");
    tcase_set_timeout(tc, 120);
    tcase_add_test(tc, projective_noise_free_reaches_machine_precision);
    tcase_add_test(tc, projective_jacobians_match_finite_differences);
    tcase_add_test(tc, projective_noisy_estimates_sigma);
    tcase_add_test(tc, projective_every_status);
    suite_add_tcase(s, tc);
    return s;
}

int main(void) { return tu_run_suite(refine_suite()); }
