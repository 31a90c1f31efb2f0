/* test_smallbase_select.c - the default solve of subsfm_sb_solve (issue 11):
 * candidates of every motion type, selection by the fitted answers (GRIC),
 * the refinement as the last stage, the report; the cases where the paper's
 * detection path returned OK with a wrong answer. */
#include <check.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "subsfm.h"
#include "testutil.h"

typedef struct window {
    int nf, np;
    double x[8 * 60 * 2], R[8 * 9], T[8 * 3], Z[60], tau;
} window;

static void make_window_rotated(window *s, int nf, int np, int motion, double tau_min,
                                double tau_max, double noise_px, double max_rotation_deg,
                                uint64_t seed)
{
    subsfm_sb_scene_options so;
    subsfm_sb_scene_options_init(&so);
    if (max_rotation_deg > 0.0) so.max_rotation_deg = max_rotation_deg;
    so.np = s->np = np;
    so.nf = s->nf = nf;
    so.motion = motion;
    so.tau_min = tau_min;
    so.tau_max = tau_max;
    so.noise_px = noise_px;
    so.seed = seed;
    ck_assert_int_eq(subsfm_sb_scene_generate(s->x, s->R, s->T, s->Z, NULL, &s->tau, &so), SUBSFM_OK);
}

static void make_window(window *s, int nf, int np, int motion, double tau_min, double tau_max,
                        double noise_px, uint64_t seed)
{
    make_window_rotated(s, nf, np, motion, tau_min, tau_max, noise_px, 0.0, seed);
}

typedef struct answer {
    double R[8 * 9], T[8 * 3], Z[60], rot_deg, tr_deg;
    subsfm_sb_report rep;
    int status;
} answer;

static void solve_default(answer *a, const window *s, const subsfm_sb_options *o)
{
    size_t bytes;
    tu_buffer ws;
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, s->nf, s->np, o), SUBSFM_OK);
    ws = tu_alloc(bytes, 0);
    subsfm_sb_report_init(&a->rep);
    a->status = subsfm_sb_solve(a->R, a->T, a->Z, &a->rep, s->x, s->nf, s->np, NULL, o, ws.ptr, bytes);
    a->rot_deg = a->tr_deg = -1.0;
    if (a->status == SUBSFM_OK || a->status == SUBSFM_NOT_CONVERGED) {
        ck_assert_int_eq(subsfm_rotation_error_mean(&a->rot_deg, s->R, a->R, s->nf), SUBSFM_OK);
        ck_assert_int_eq(subsfm_translation_error(&a->tr_deg, s->T, a->T, s->nf), SUBSFM_OK);
    }
    tu_free(&ws);
}

START_TEST(noise_free_windows_exact_with_their_type)
{
    /* every type at 3, 4, 5 and 8 frames: the simplest exact model wins */
    static const int frames[] = { 3, 4, 5, 8 };
    int f, motion;
    for (f = 0; f < 4; ++f)
        for (motion = SUBSFM_MOTION_GENERAL; motion <= SUBSFM_MOTION_LINEAR; ++motion) {
            window s;
            answer a;
            int nf = frames[f], expect = motion == SUBSFM_MOTION_GENERAL && nf == 3
                                             ? SUBSFM_MOTION_PLANAR : motion;
            make_window(&s, nf, 20, motion, 0.1, 0.3, 0.0, (uint64_t)(11 + f));
            solve_default(&a, &s, NULL);
            ck_assert_msg(a.status == SUBSFM_OK, "nf %d motion %d status %d", nf, motion, a.status);
            ck_assert_msg(a.rep.motion == expect, "nf %d motion %d chose %d", nf, motion, a.rep.motion);
            ck_assert_msg(a.rot_deg < 1e-8 && a.tr_deg < 1e-6, "nf %d motion %d: %g %g deg", nf,
                          motion, a.rot_deg, a.tr_deg);
            ck_assert(a.rep.stages & SUBSFM_SB_STAGE_REFINE);
            ck_assert_int_eq(a.rep.inliers, 20); /* every track: a plain solve (was 0) */
            ck_assert(a.rep.stages & SUBSFM_SB_STAGE_LINEAR);
            ck_assert(!(a.rep.stages & SUBSFM_SB_STAGE_GENERAL) == (nf < 4));
            ck_assert(a.rep.criterion_margin > 0.0 && a.rep.runner_up_motion != a.rep.motion);
            ck_assert(a.rep.cost_after <= a.rep.cost_before);
            if (a.rep.motion == SUBSFM_MOTION_PLANAR) {   /* the plane of the centres */
                const double *n = a.rep.normal;
                int i;
                ck_assert(fabs(n[0] * n[0] + n[1] * n[1] + n[2] * n[2] - 1.0) < 1e-12);
                for (i = 1; i < nf; ++i)
                    ck_assert(fabs(n[0] * a.T[3 * i] + n[1] * a.T[3 * i + 1] + n[2] * a.T[3 * i + 2]) <
                              1e-9 * (1.0 + fabs(a.T[3 * i]) + fabs(a.T[3 * i + 1]) + fabs(a.T[3 * i + 2])));
            }
        }
}
END_TEST

/* The re-projection cost F (frames 0..nf-1) after refining the answer a of
 * window s without constraints: an unconstrained optimum stays where it is. */
static double refined_cost(const window *s, const answer *a)
{
    subsfm_refine_options ro;
    subsfm_refine_report rr;
    double R[8 * 9], T[8 * 3], Z[60];
    size_t bytes;
    tu_buffer ws;
    subsfm_refine_options_init(&ro);
    ro.max_iterations = 50;
    ck_assert_int_eq(subsfm_refine_workspace_size(&bytes, s->nf, s->np, &ro), SUBSFM_OK);
    ws = tu_alloc(bytes, 0);
    subsfm_refine_report_init(&rr);
    ck_assert_int_eq(subsfm_refine_solve(R, T, Z, NULL, NULL, &rr, NULL, s->x, a->R, a->T, a->Z, NULL,
                                         NULL, s->nf, s->np, &ro, ws.ptr, bytes), SUBSFM_OK);
    tu_free(&ws);
    return rr.final_cost;
}

START_TEST(the_answer_is_the_unconstrained_optimum)
{
    /* planar and linear scenes at 1 px, 4 and 6 frames: the type reported is
     * the one GRIC detects, the answer the unconstrained re-projection
     * optimum (answer_motion GENERAL): refining it without constraints lowers
     * F by less than 1e-6 of it. The constrained fits returned before for
     * the detected type were lowered by 2e-5 to 7% (10 of these 12 windows;
     * the other two, planar at 4 frames, were reported general). */
    static const int frames[] = { 4, 6 };
    int f, motion, seed, detected = 0, cases = 0;
    for (f = 0; f < 2; ++f)
        for (motion = SUBSFM_MOTION_PLANAR; motion <= SUBSFM_MOTION_LINEAR; ++motion)
            for (seed = 0; seed < 3; ++seed) {
                window s;
                answer a;
                double F;
                make_window(&s, frames[f], 30, motion, 0.15, 0.3, 1.0, (uint64_t)(70 + seed));
                solve_default(&a, &s, NULL);
                ck_assert_int_eq(a.status, SUBSFM_OK);
                ck_assert_int_eq(a.rep.answer_motion, SUBSFM_MOTION_GENERAL);
                F = refined_cost(&s, &a);
                ck_assert_msg(F >= (1.0 - 1e-6) * a.rep.cost_after, "nf %d motion %d seed %d: %g -> %g",
                              frames[f], motion, seed, a.rep.cost_after, F);
                detected += a.rep.motion == motion;
                ++cases;
            }
    ck_assert_msg(detected >= cases - 3, "type detected in %d of %d", detected, cases);
}
END_TEST

START_TEST(wide_baselines_solved_by_the_two_view_start)
{
    /* noise-free windows at tau 0.6-0.95 with rotations up to 20 degrees: every
     * small-baseline start failed on 1 or 2 of the 8 seeds of most cells
     * (SUBSFM_ERR_NO_CONVERGENCE: general 3 and 6 frames seed 1, planar 3 and 4
     * seed 6, linear 3, 4, 6 seeds 4 and 7); the two-view start of the widest
     * pair, refined, recovers every one exactly */
    static const int frames[] = { 3, 4, 6 };
    int f, motion, seed;
    for (f = 0; f < 3; ++f)
        for (motion = SUBSFM_MOTION_GENERAL; motion <= SUBSFM_MOTION_LINEAR; ++motion)
            for (seed = 0; seed < 8; ++seed) {
                window s;
                answer a;
                make_window_rotated(&s, frames[f], 20, motion, 0.6, 0.95, 0.0, 20.0, (uint64_t)seed);
                solve_default(&a, &s, NULL);
                ck_assert_msg(a.status == SUBSFM_OK, "nf %d motion %d seed %d: status %d", frames[f],
                              motion, seed, a.status);
                ck_assert_msg(a.rot_deg < 1e-8 && a.tr_deg < 1e-6, "nf %d motion %d seed %d: %g %g deg",
                              frames[f], motion, seed, a.rot_deg, a.tr_deg);
                ck_assert(a.rep.stages & SUBSFM_SB_STAGE_WIDE);
            }
}
END_TEST

START_TEST(misfit_is_qualified_never_ok)
{
    /* the honest report: a window whose best answer leaves residuals far
     * above the noise level the data imply (here the caller's noise_sigma,
     * 0.1 px, against 2 px of noise) is SUBSFM_NOT_CONVERGED with misfit = 1
     * (it was SUBSFM_OK, or SUBSFM_ROTATION_ONLY: every track capped in GRIC);
     * with the true level, or without one, the same windows are OK */
    const double px = 1.0 / 250.0;   /* the generator's focal length: 500 px, 90 degrees */
    int seed;
    for (seed = 0; seed < 5; ++seed) {
        window s;
        answer a, b, c;
        subsfm_sb_options o;
        make_window(&s, 8, 20, SUBSFM_MOTION_GENERAL, 0.1, 0.3, 2.0, (uint64_t)(40 + seed));
        subsfm_sb_options_init(&o);
        o.noise_sigma = 0.1 * px;
        solve_default(&a, &s, &o);
        ck_assert_msg(a.status == SUBSFM_NOT_CONVERGED && a.rep.misfit == 1, "seed %d: status %d misfit %d",
                      seed, a.status, a.rep.misfit);
        ck_assert(a.rep.data_noise_level == o.noise_sigma);
        ck_assert(a.rep.residual > SUBSFM_SB_OK_RESIDUAL_FACTOR * a.rep.data_noise_level);
        o.noise_sigma = 2.0 * px;
        solve_default(&b, &s, &o);
        ck_assert_msg(b.status == SUBSFM_OK && b.rep.misfit == 0, "seed %d: status %d", seed, b.status);
        solve_default(&c, &s, NULL);
        ck_assert_msg(c.status == SUBSFM_OK && c.rep.misfit == 0, "seed %d: status %d", seed, c.status);
        ck_assert(c.rep.data_noise_level == 0.0);
        ck_assert(a.rot_deg < 2.0 * b.rot_deg + 0.1);   /* the qualified answer: the best fit */
    }
}
END_TEST

START_TEST(three_frames_are_not_called_linear)
{
    /* 3 frames, planar motion at 1 px: the paper's ratio rule (no noise level
     * below 5 frames) called such windows linear; the fitted answers do not */
    int seed, planar = 0;
    for (seed = 0; seed < 10; ++seed) {
        window s;
        answer a;
        make_window(&s, 3, 40, SUBSFM_MOTION_PLANAR, 0.15, 0.3, 1.0, (uint64_t)(100 + seed));
        solve_default(&a, &s, NULL);
        ck_assert_int_eq(a.status, SUBSFM_OK);
        planar += a.rep.motion == SUBSFM_MOTION_PLANAR;
    }
    ck_assert_msg(planar >= 9, "planar chosen in %d of 10", planar);
}
END_TEST

START_TEST(tiny_translation_is_rotation_only)
{
    /* tau 0.001-0.002 at 1 px, 8 frames, no noise_sigma: the detection path
     * returned OK with the translation 20-116 degrees off (issue 11) */
    int seed;
    for (seed = 0; seed < 6; ++seed) {
        window s;
        answer a;
        double err;
        make_window(&s, 8, 20, SUBSFM_MOTION_GENERAL, 0.001, 0.002, 1.0, (uint64_t)seed);
        solve_default(&a, &s, NULL);
        ck_assert_msg(a.status == SUBSFM_ROTATION_ONLY, "seed %d status %d", seed, a.status);
        ck_assert_int_eq(a.rep.motion, SUBSFM_MOTION_ROTATION);
        ck_assert_int_eq(subsfm_rotation_error_mean(&err, s.R, a.R, s.nf), SUBSFM_OK);
        ck_assert_msg(err < 0.5, "rotation %g deg", err);
        ck_assert(a.T[3] == 0.0 && a.Z[0] == 1.0);
    }
}
END_TEST

/* The images in one frame (R, T) of P points on the 3-D line
 * (0.5, -0.2, 2.5) + t (1, 0.7, 0.8), t = -0.9 + 0.09 p: equation (1). */
static void line_images(double *xi, const double R[9], const double T[3], int P)
{
    int p, k;
    for (p = 0; p < P; ++p) {
        const double t = -0.9 + 0.09 * p;
        const double d[3] = { 0.5 + t - T[0], -0.2 + 0.7 * t - T[1], 2.5 + 0.8 * t - T[2] };
        double y[3];
        for (k = 0; k < 3; ++k) y[k] = R[3 * k] * d[0] + R[3 * k + 1] * d[1] + R[3 * k + 2] * d[2];
        xi[2 * p] = y[0] / y[2];
        xi[2 * p + 1] = y[1] / y[2];
    }
}

/* The default solve of x (nf x np) is SUBSFM_ERR_DEGENERATE. */
static void expect_degenerate(const double *x, int nf, int np)
{
    double R[8 * 9], T[8 * 3], Z[60];
    size_t bytes;
    tu_buffer ws;
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, nf, np, NULL), SUBSFM_OK);
    ws = tu_alloc(bytes, 0);
    ck_assert_int_eq(subsfm_sb_solve(R, T, Z, NULL, x, nf, np, NULL, NULL, ws.ptr, bytes),
                     SUBSFM_ERR_DEGENERATE);
    tu_free(&ws);
}

START_TEST(collinear_points_are_degenerate)
{
    /* D2 of the reliability probe: 20 points on one 3-D line, no noise; some
     * other motion re-projects them exactly */
    enum { F = 8, P = 20 };
    double x[F * P * 2], Rt[F * 9], Tt[F * 3];
    int i, k;
    for (i = 0; i < F; ++i) {
        /* a small rotation about a varying axis: I + [w]x + [w]x^2 / 2 with
         * w = (0.02 i, 0.01 i, 0.01 i), rows orthonormalised */
        double a = 0.02 * i, b = 0.01 * i, c = 0.01 * i, Ri[9];
        Ri[0] = 1 - (b * b + c * c) / 2; Ri[1] = -c + a * b / 2; Ri[2] = b + a * c / 2;
        Ri[3] = c + a * b / 2; Ri[4] = 1 - (a * a + c * c) / 2; Ri[5] = -a + b * c / 2;
        Ri[6] = -b + a * c / 2; Ri[7] = a + b * c / 2; Ri[8] = 1 - (a * a + b * b) / 2;
        {   /* orthonormalise the rows */
            double *r0 = Ri, *r1 = Ri + 3, *r2 = Ri + 6, n, d;
            n = sqrt(r0[0] * r0[0] + r0[1] * r0[1] + r0[2] * r0[2]);
            for (k = 0; k < 3; ++k) r0[k] /= n;
            d = r1[0] * r0[0] + r1[1] * r0[1] + r1[2] * r0[2];
            for (k = 0; k < 3; ++k) r1[k] -= d * r0[k];
            n = sqrt(r1[0] * r1[0] + r1[1] * r1[1] + r1[2] * r1[2]);
            for (k = 0; k < 3; ++k) r1[k] /= n;
            r2[0] = r0[1] * r1[2] - r0[2] * r1[1];
            r2[1] = r0[2] * r1[0] - r0[0] * r1[2];
            r2[2] = r0[0] * r1[1] - r0[1] * r1[0];
        }
        memcpy(Rt + 9 * i, Ri, sizeof Ri);
        Tt[3 * i] = i ? 0.3 * cos(1.3 * i) : 0;
        Tt[3 * i + 1] = i ? 0.3 * sin(0.7 * i) : 0;
        Tt[3 * i + 2] = i ? 0.1 * cos(2.1 * i) : 0;
        line_images(x + (size_t)i * P * 2, Ri, Tt + 3 * i, P);
    }
    expect_degenerate(x, F, P);
}
END_TEST

/* The images x (nf x P) of line_images' line under rotations 0.02 i about
 * (1 + i, 2 - i, 0.5 i) and centres (0.3 cos(1.3 i + phase), 0.3 sin(0.7 i),
 * 0.1 cos(2.1 i)), frame 0 the identity. */
static void axis_line_window(double *x, int nf, int P, double phase)
{
    int i;
    for (i = 0; i < nf; ++i) {
        const double Tt[3] = { i ? 0.3 * cos(1.3 * i + phase) : 0, i ? 0.3 * sin(0.7 * i) : 0,
                               i ? 0.1 * cos(2.1 * i) : 0 };
        const double ax[3] = { 1.0 + i, 2.0 - i, 0.5 * i }, ang = 0.02 * i;
        const double n = sqrt(ax[0] * ax[0] + ax[1] * ax[1] + ax[2] * ax[2]);
        const double u[3] = { ax[0] / n, ax[1] / n, ax[2] / n }, c = cos(ang), sn = sin(ang), v = 1 - c;
        const double Ri[9] = { c + u[0] * u[0] * v, u[0] * u[1] * v - u[2] * sn, u[0] * u[2] * v + u[1] * sn,
                               u[1] * u[0] * v + u[2] * sn, c + u[1] * u[1] * v, u[1] * u[2] * v - u[0] * sn,
                               u[2] * u[0] * v - u[1] * sn, u[2] * u[1] * v + u[0] * sn, c + u[2] * u[2] * v };
        line_images(x + (size_t)i * P * 2, Ri, Tt, P);
    }
}

START_TEST(collinear_points_defeat_the_two_view_start)
{
    /* D2 of tests/fuzz/known/sb_accuracy_repro.c: 20 points on one 3-D line, 8
     * frames, rotations 0.02 i about (1 + i, 2 - i, 0.5 i), noise-free. The
     * eight-point normal matrix has a null space of more than one line there;
     * before that check the wide-baseline start won the scouts and the answer
     * came back OK, residual 1e-3, off the line */
    enum { F = 8, P = 20 };
    double x[F * P * 2];
    axis_line_window(x, F, P, 0.0);
    expect_degenerate(x, F, P);
}
END_TEST

/* A deterministic standard normal deviate (12 uniforms of an LCG, less 6). */
static double lcg_normal(uint64_t *state)
{
    double sum = 0.0;
    int k;
    for (k = 0; k < 12; ++k) {
        *state = *state * 6364136223846793005ULL + 1442695040888963407ULL;
        sum += (double)(*state >> 11) / 9007199254740992.0;
    }
    return sum - 6.0;
}

START_TEST(noisy_collinear_points_are_degenerate)
{
    /* the line of line_images seen by 4 and 8 frames (rotations 0.02 i about
     * (1 + i, 2 - i, 0.5 i), centres as collinear_points_defeat_the_two_view_start)
     * with 1 px of noise at f = 250 px: came back OK, 0.9-1.7 px residuals, in
     * 16 of 16 such windows of bench/realwin_honest.py (4 and 8 frames); now every
     * frame's images lie on a 2-D line within the noise: DEGENERATE */
    static const int frames[] = { 4, 8 }, points[] = { 10, 20 };
    int f, k, seed;
    for (f = 0; f < 2; ++f)
        for (k = 0; k < 2; ++k)
            for (seed = 0; seed < 2; ++seed) {
                const int nf = frames[f], P = points[k];
                double x[8 * 20 * 2];
                uint64_t state = (uint64_t)(1000 * nf + 10 * P + seed);
                int j;
                axis_line_window(x, nf, P, (double)seed);
                for (j = 0; j < 2 * nf * P; ++j) x[j] += lcg_normal(&state) / 250.0;
                {
                    double R[8 * 9], T[8 * 3], Z[20];
                    subsfm_sb_options o;
                    size_t bytes;
                    tu_buffer ws;
                    int robust;
                    for (robust = SUBSFM_SB_ROBUST_OFF; robust <= SUBSFM_SB_ROBUST_AUTO; robust += 2) {
                        subsfm_status st;
                        subsfm_sb_options_init(&o);
                        o.robust = robust;
                        ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, nf, P, &o), SUBSFM_OK);
                        ws = tu_alloc(bytes, 0);
                        st = subsfm_sb_solve(R, T, Z, NULL, x, nf, P, NULL, &o, ws.ptr, bytes);
                        tu_free(&ws);
                        ck_assert_msg(st == SUBSFM_ERR_DEGENERATE, "nf %d np %d seed %d robust %d: status %d",
                                      nf, P, seed, robust, st);
                    }
                }
            }
}
END_TEST

START_TEST(noise_free_wide_windows_exact_with_their_type)
{
    /* noise-free 8 x 20 windows at tau 0.5-0.9: the paper's detection path had
     * returned OK as another motion type, 19 degrees off, in 1-9% of the seeds
     * (issue 11); the default solve returns each exactly with its type */
    int motion, seed;
    for (motion = SUBSFM_MOTION_GENERAL; motion <= SUBSFM_MOTION_LINEAR; ++motion)
        for (seed = 0; seed < 12; ++seed) {
            window s;
            answer a;
            make_window(&s, 8, 20, motion, 0.5, 0.9, 0.0, (uint64_t)seed);
            solve_default(&a, &s, NULL);
            ck_assert_msg(a.status == SUBSFM_OK && a.rep.motion == motion, "motion %d seed %d: status %d type %d",
                          motion, seed, a.status, a.rep.motion);
            ck_assert_msg(a.rot_deg < 1e-8 && a.tr_deg < 1e-6, "motion %d seed %d: %g %g deg", motion,
                          seed, a.rot_deg, a.tr_deg);
        }
}
END_TEST

START_TEST(bare_algebraic_answer_and_the_old_detection)
{
    window s;
    answer a, b, c;
    subsfm_sb_options o;
    make_window(&s, 8, 20, SUBSFM_MOTION_GENERAL, 0.1, 0.2, 1.0, 5);
    solve_default(&a, &s, NULL);
    subsfm_sb_options_init(&o);
    o.refine_iterations = 0;
    solve_default(&b, &s, &o);
    ck_assert_int_eq(a.status, SUBSFM_OK);
    ck_assert_int_eq(b.status, SUBSFM_OK);
    ck_assert(!(b.rep.stages & SUBSFM_SB_STAGE_REFINE) && (a.rep.stages & SUBSFM_SB_STAGE_REFINE));
    ck_assert(a.rep.cost_after < b.rep.cost_after);
    o.refine_iterations = 20;
    o.select = 0;
    solve_default(&c, &s, &o);
    ck_assert_int_eq(c.status, SUBSFM_OK);
    ck_assert_int_eq(c.rep.stages, 0);
    o.select = 2;
    {
        size_t bytes;
        ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, 8, 20, &o), SUBSFM_ERR_BAD_OPTION);
        o.select = 1;
        o.refine_iterations = 1001;
        ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, 8, 20, &o), SUBSFM_ERR_BAD_OPTION);
    }
}
END_TEST

START_TEST(workspace_rules_of_the_default_solve)
{
    window s;
    double R[8 * 9], T[8 * 3], Z[60], R2[8 * 9];
    size_t bytes;
    tu_buffer ws;
    make_window(&s, 5, 20, SUBSFM_MOTION_PLANAR, 0.1, 0.2, 1.0, 3);
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, 5, 20, NULL), SUBSFM_OK);
    ws = tu_alloc(bytes, 0);
    ck_assert_int_eq(subsfm_sb_solve(R, T, Z, NULL, s.x, 5, 20, NULL, NULL, ws.ptr, bytes - 1),
                     SUBSFM_ERR_WORKSPACE_TOO_SMALL);
    ck_assert_int_eq(subsfm_sb_solve(R, T, Z, NULL, s.x, 5, 20, NULL, NULL, ws.ptr, bytes), SUBSFM_OK);
    memset(ws.ptr, 0xA5, bytes);
    ck_assert_int_eq(subsfm_sb_solve(R2, T, Z, NULL, s.x, 5, 20, NULL, NULL, ws.ptr, bytes), SUBSFM_OK);
    ck_assert(tu_max_abs_diff(R, R2, 9 * 5) == 0.0 && memcmp(R, R2, sizeof(double) * 9 * 5) == 0);
    tu_free(&ws);
}
END_TEST

int main(void)
{
    Suite *s = suite_create("smallbase_select");
    TCase *tc = tcase_create("select");
    tcase_set_timeout(tc, 120);
    tcase_add_test(tc, noise_free_windows_exact_with_their_type);
    tcase_add_test(tc, the_answer_is_the_unconstrained_optimum);
    tcase_add_test(tc, wide_baselines_solved_by_the_two_view_start);
    tcase_add_test(tc, misfit_is_qualified_never_ok);
    tcase_add_test(tc, three_frames_are_not_called_linear);
    tcase_add_test(tc, tiny_translation_is_rotation_only);
    tcase_add_test(tc, collinear_points_are_degenerate);
    tcase_add_test(tc, collinear_points_defeat_the_two_view_start);
    tcase_add_test(tc, noisy_collinear_points_are_degenerate);
    tcase_add_test(tc, noise_free_wide_windows_exact_with_their_type);
    tcase_add_test(tc, bare_algebraic_answer_and_the_old_detection);
    tcase_add_test(tc, workspace_rules_of_the_default_solve);
    suite_add_tcase(s, tc);
    return tu_run_suite(s);
}
