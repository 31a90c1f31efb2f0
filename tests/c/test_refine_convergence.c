/* test_refine_convergence.c - Check suite for the refinement's stopping
 * rules (issue 12): a start at the optimum is recognised in one Jacobian and
 * one damped step (the report's iterations <= 2), a start one small step
 * from the optimum still moves to it, calibrated (general and planar) and
 * projective; the engine's chord steps (lm.c) reach the minimum the damped
 * steps alone reach. The optimum is the solver's own answer from a perturbed start
 * at 1 px noise; its points X are passed back (depths Z alone would put X_p
 * on frame 0's observed ray, not at the optimum). Those cases ask for the
 * exact minimum (uncertainty_tolerance 0); the statistical stop's own cases
 * follow them. */
#include "testutil.h"
#include "test_refine_scenes.h"
#include "refine/refine.h"
#include <stddef.h>

typedef struct calib_out {
    double R[NF * 9], T[NF * 3], X[NP * 3], Z[NP], n[3];
    subsfm_refine_report rep;
} calib_out;

static int solve_calibrated(calib_out *o, const scene *s, const double *R, const double *T,
                            const double *X, const double *normal, int planar)
{
    subsfm_refine_options opt;
    size_t sz = 0;
    tu_buffer ws;
    int st;
    subsfm_refine_options_init(&opt);
    opt.focal_px = FOCAL;
    opt.planar = planar;
    opt.uncertainty_tolerance = 0.0; /* these cases are about the exact minimum */
    ck_assert_int_eq(subsfm_refine_workspace_size(&sz, NF, NP, &opt), SUBSFM_OK);
    ws = tu_alloc(sz, 0);
    subsfm_refine_report_init(&o->rep);
    st = subsfm_refine_solve(o->R, o->T, o->Z, o->X, planar ? o->n : NULL, &o->rep, NULL, s->x, R,
                             T, NULL, X, normal, NF, NP, &opt, ws.ptr, sz);
    tu_free(&ws);
    return st;
}

/* The optimum of scene `seed` (1 px), refined from a start 2 degrees / 10% off. */
static void calibrated_optimum(calib_out *opt, scene *s, uint64_t seed, int planar)
{
    double R[NF * 9], T[NF * 3], X[NP * 3];
    draw_scene(s, seed, planar, 0.2, 1.0);
    perturb(R, T, X, s, seed + 1000, 2.0, 0.1);
    ck_assert_int_eq(solve_calibrated(opt, s, R, T, X, planar ? s->n : NULL, planar), SUBSFM_OK);
    ck_assert_int_ge(opt->rep.accepted, 3); /* it had to move */
}

START_TEST(calibrated_converged_start_returns_at_once)
{
    const int planar = _i;
    int seed;
    for (seed = 1; seed <= 5; ++seed) {
        scene s;
        calib_out opt, again;
        calibrated_optimum(&opt, &s, 40 + (uint64_t)seed, planar);
        ck_assert_int_eq(solve_calibrated(&again, &s, opt.R, opt.T, opt.X, planar ? opt.n : NULL, planar),
                         SUBSFM_OK);
        ck_assert_int_le(again.rep.iterations, 2);
        ck_assert_int_ne(again.rep.termination, SUBSFM_REFINE_STOP_MAX_ITERATIONS);
        /* at the optimum: the cost does not move beyond rounding */
        ck_assert_double_le(again.rep.final_cost, again.rep.initial_cost);
        ck_assert_double_le(fabs(again.rep.initial_cost - opt.rep.final_cost), 1e-12 * opt.rep.final_cost);
        ck_assert_double_le(tu_max_abs_diff(again.R, opt.R, NF * 9), 1e-7);
    }
}
END_TEST

/* A start one small step from the optimum (rotations 1e-3 degrees, centres
 * and points 1e-4 relative) must not be taken for converged: it returns to
 * the optimum's cost to 1e-12 and to its cameras. */
START_TEST(calibrated_start_one_step_away_moves_to_the_optimum)
{
    const int planar = _i;
    int seed;
    for (seed = 1; seed <= 5; ++seed) {
        scene s, near;
        calib_out opt, back;
        double R[NF * 9], T[NF * 3], X[NP * 3];
        calibrated_optimum(&opt, &s, 60 + (uint64_t)seed, planar);
        near = s; /* perturb() moves the scene's ground truth: make the optimum that */
        memcpy(near.R, opt.R, sizeof opt.R);
        memcpy(near.T, opt.T, sizeof opt.T);
        memcpy(near.X, opt.X, sizeof opt.X);
        perturb(R, T, X, &near, 80 + (uint64_t)seed, 1e-3, 1e-4);
        ck_assert_int_eq(solve_calibrated(&back, &s, R, T, X, planar ? opt.n : NULL, planar), SUBSFM_OK);
        /* the start was measurably off, and the solver moved */
        ck_assert_double_gt(back.rep.initial_cost, opt.rep.final_cost * (1.0 + 1e-6));
        ck_assert_int_ge(back.rep.accepted, 1);
        ck_assert_double_le(fabs(back.rep.final_cost - opt.rep.final_cost), 1e-12 * opt.rep.final_cost);
        ck_assert_double_le(rotation_error_deg(opt.R, back.R, NF), 1e-5);
    }
}
END_TEST

/* Chord steps on (the public entry points) and off: the same minimum. Both
 * stop once a step lowers the cost by less than function_tolerance (1e-12)
 * of it, so their costs agree to about that; the rotations then differ by
 * what so flat a minimum allows (measured on 20 scenes each: 1.2e-8 at most,
 * masked planar; general 4.4e-9). _i: planar (bit 0), every third entry of
 * frames 1.. unobserved (bit 1). */
START_TEST(chord_steps_reach_the_same_minimum)
{
    const int planar = _i & 1, masked = _i >> 1;
    int seed, k, c;
    for (seed = 1; seed <= 5; ++seed) {
        scene s;
        double R[NF * 9], T[NF * 3], X[NP * 3], Ro[2][NF * 9], To[2][NF * 3], Zo[2][NP];
        unsigned char vis[NF * NP];
        subsfm_refine_options o;
        subsfm_refine_report rep[2];
        size_t sz = 0;
        tu_buffer ws;
        draw_scene(&s, 500 + (uint64_t)seed, planar, 0.2, 1.0);
        perturb(R, T, X, &s, 900 + (uint64_t)seed, 2.0, 0.1);
        memset(vis, 1, sizeof vis);
        if (masked)
            for (k = NP; k < NF * NP; ++k) vis[k] = (k % 3) != 0;
        subsfm_refine_options_init(&o);
        o.focal_px = FOCAL;
        o.planar = planar;
        o.uncertainty_tolerance = 0.0;
        ck_assert_int_eq(subsfm_refine_workspace_size(&sz, NF, NP, &o), SUBSFM_OK);
        ws = tu_alloc(sz, 0);
        for (c = 0; c < 2; ++c) {
            subsfm_refine_report_init(&rep[c]);
            ck_assert_int_eq(sf_refine_solve_calibrated(Ro[c], To[c], Zo[c], NULL, NULL, &rep[c], NULL, s.x,
                                                        vis, R, T, NULL, X, planar ? s.n : NULL, NF, NP,
                                                        &o, ws.ptr, sz, c),
                             SUBSFM_OK);
        }
        tu_free(&ws);
        ck_assert_double_le(fabs(rep[1].final_cost - rep[0].final_cost), 1e-12 * rep[0].final_cost);
        ck_assert_double_le(tu_max_abs_diff(Ro[0], Ro[1], NF * 9), 1e-7);
    }
}
END_TEST

START_TEST(projective_converged_start_returns_at_once)
{
    int seed;
    for (seed = 1; seed <= 3; ++seed) {
        pscene s;
        proj_out opt, again, back;
        double P[PM * 12], X[4 * PN];
        draw_projective(&s, 300 + (uint64_t)seed, 1.0);
        ck_assert_int_eq(solve_projective(&opt, s.u, s.P, s.X, NULL), SUBSFM_OK);
        ck_assert_int_ge(opt.rep.accepted, 2);
        ck_assert_int_eq(solve_projective(&again, s.u, opt.P, opt.X, NULL), SUBSFM_OK);
        ck_assert_int_le(again.rep.iterations, 2);
        ck_assert_double_le(again.rep.final_cost, again.rep.initial_cost);
        ck_assert_double_le(fabs(again.rep.final_cost - opt.rep.final_cost), 1e-12 * opt.rep.final_cost);
        /* one small step away: back to the optimum's cost */
        memcpy(s.P, opt.P, sizeof opt.P);
        memcpy(s.X, opt.X, sizeof opt.X);
        perturb_projective(P, X, &s, 500 + (uint64_t)seed, 1e-6);
        ck_assert_int_eq(solve_projective(&back, s.u, P, X, NULL), SUBSFM_OK);
        ck_assert_double_gt(back.rep.initial_cost, opt.rep.final_cost * (1.0 + 1e-8));
        ck_assert_int_ge(back.rep.accepted, 1);
        ck_assert_double_le(fabs(back.rep.final_cost - opt.rep.final_cost), 1e-11 * opt.rep.final_cost);
    }
}
END_TEST

/* ---- the statistical stop (uncertainty_tolerance, lm.c top) ---------------- */

/* The default solve (tol 0.1) and the exact one (tol 0) of one start. */
static void solve_both(subsfm_refine_report rep[2], const scene *s, const unsigned char *vis,
                       const double *R, const double *T, const double *X, int planar,
                       subsfm_refine_options *o)
{
    size_t sz = 0;
    tu_buffer ws;
    double Ro[NF * 9], To[NF * 3], Zo[NP];
    int c;
    o->focal_px = FOCAL;
    o->planar = planar;
    ck_assert_int_eq(subsfm_refine_workspace_size(&sz, NF, NP, o), SUBSFM_OK);
    ws = tu_alloc(sz, 0);
    for (c = 0; c < 2; ++c) {
        o->uncertainty_tolerance = c == 0 ? 0.1 : 0.0;
        subsfm_refine_report_init(&rep[c]);
        ck_assert_int_eq(subsfm_refine_solve_visible(Ro, To, Zo, NULL, NULL, &rep[c], NULL, s->x, vis, R, T,
                                                     NULL, X, planar ? s->n : NULL, NF, NP, o, ws.ptr, sz),
                         SUBSFM_OK);
    }
    tu_free(&ws);
}

/* The stop's promise: the result is within tol standard errors of the exact
 * minimum in the metric of the estimate's covariance, d^2 = (F - F*) /
 * sigma^2 with sigma^2 = F* / dof (for a quadratic cost F - F* = dx^T H dx,
 * and d bounds |dx_j| / SE_j for every unknown j). General, planar and masked
 * scenes at 0.3, 1 and 3 px; the stop fires and saves attempts. */
START_TEST(statistical_stop_stays_within_its_tolerance)
{
    const int planar = _i & 1, masked = _i >> 1;
    static const double noise[3] = { 0.3, 1.0, 3.0 };
    int seed, k, fired = 0, saved = 0, cases = 0;
    for (seed = 1; seed <= 4; ++seed)
        for (k = 0; k < 3; ++k) {
            scene s;
            double R[NF * 9], T[NF * 3], X[NP * 3], dof, d2;
            unsigned char vis[NF * NP];
            subsfm_refine_options o;
            subsfm_refine_report rep[2];
            int e, observed = NF * NP;
            draw_scene(&s, 700 + (uint64_t)seed, planar, 0.2, noise[k]);
            perturb(R, T, X, &s, 800 + (uint64_t)seed, 2.0, 0.1);
            memset(vis, 1, sizeof vis);
            if (masked)
                for (e = NP; e < NF * NP; ++e)
                    if (e % 3 == 0) {
                        vis[e] = 0;
                        --observed;
                    }
            subsfm_refine_options_init(&o);
            solve_both(rep, &s, vis, R, T, X, planar, &o);
            dof = 2.0 * observed - (planar ? 5.0 * (NF - 1) + 1.0 : 6.0 * (NF - 1) - 1.0) - 3.0 * NP;
            d2 = (rep[0].final_cost - rep[1].final_cost) / (rep[1].final_cost / dof);
            ck_assert_msg(d2 >= -1e-9 && d2 <= 0.1 * 0.1, "seed %d noise %g: %g standard errors", seed,
                          noise[k], sqrt(fabs(d2)));
            ck_assert_int_le(rep[0].iterations, rep[1].iterations);
            fired += rep[0].termination == SUBSFM_REFINE_STOP_UNCERTAINTY;
            saved += rep[0].iterations < rep[1].iterations;
            ++cases;
        }
    ck_assert_msg(fired >= cases - 1 && saved >= cases - 1, "fired %d saved %d of %d", fired, saved, cases);
}
END_TEST

/* Noise-free data: the step left is the whole cost, never below tol^2 F /
 * dof, so the default still reaches machine precision; a robust loss and
 * tol = 0 never take the statistical stop. */
START_TEST(statistical_stop_leaves_exact_fits_and_robust_losses)
{
    int seed;
    for (seed = 1; seed <= 3; ++seed) {
        scene s;
        double R[NF * 9], T[NF * 3], X[NP * 3];
        unsigned char vis[NF * NP];
        subsfm_refine_options o;
        subsfm_refine_report rep[2];
        memset(vis, 1, sizeof vis);
        draw_scene(&s, 600 + (uint64_t)seed, 0, 0.2, 0.0);
        perturb(R, T, X, &s, 650 + (uint64_t)seed, 2.0, 0.1);
        subsfm_refine_options_init(&o);
        solve_both(rep, &s, vis, R, T, X, 0, &o);
        ck_assert_int_ne(rep[0].termination, SUBSFM_REFINE_STOP_UNCERTAINTY);
        ck_assert_double_le(FOCAL * sqrt(rep[0].final_cost / (NF * NP)), 1e-10); /* px */
        draw_scene(&s, 600 + (uint64_t)seed, 0, 0.2, 1.0);
        subsfm_refine_options_init(&o);
        o.loss = SUBSFM_LOSS_HUBER;
        o.loss_scale_px = 2.0;
        solve_both(rep, &s, vis, R, T, X, 0, &o);
        ck_assert_int_ne(rep[0].termination, SUBSFM_REFINE_STOP_UNCERTAINTY);
        ck_assert_int_ne(rep[1].termination, SUBSFM_REFINE_STOP_UNCERTAINTY);
        ck_assert(rep[0].final_cost == rep[1].final_cost); /* the same path */
    }
}
END_TEST

/* The option: negative or non-finite is BAD_OPTION; a struct of the first
 * published layout (before uncertainty_tolerance) is accepted with the
 * default 0.1. */
START_TEST(uncertainty_tolerance_option)
{
    subsfm_refine_options o, old;
    subsfm_refine_report rep[2];
    scene s;
    double R[NF * 9], T[NF * 3], X[NP * 3], Ro[NF * 9], To[NF * 3], Zo[NP];
    size_t sz = 0;
    tu_buffer ws;
    int c;
    subsfm_refine_options_init(&o);
    ck_assert_double_eq(o.uncertainty_tolerance, 0.1);
    o.uncertainty_tolerance = -1e-3;
    ck_assert_int_eq(subsfm_refine_workspace_size(&sz, NF, NP, &o), SUBSFM_ERR_BAD_OPTION);
    o.uncertainty_tolerance = NAN;
    ck_assert_int_eq(subsfm_refine_workspace_size(&sz, NF, NP, &o), SUBSFM_ERR_BAD_OPTION);
    o.uncertainty_tolerance = INFINITY;
    ck_assert_int_eq(subsfm_refine_workspace_size(&sz, NF, NP, &o), SUBSFM_ERR_BAD_OPTION);
    subsfm_refine_options_init(&o);
    o.focal_px = FOCAL;
    old = o;
    old.struct_size = offsetof(subsfm_refine_options, uncertainty_tolerance);
    old.uncertainty_tolerance = -5.0; /* beyond the caller's struct: never read */
    ck_assert_int_eq(subsfm_refine_workspace_size(&sz, NF, NP, &old), SUBSFM_OK);
    ws = tu_alloc(sz, 0);
    draw_scene(&s, 42, 0, 0.2, 1.0);
    perturb(R, T, X, &s, 43, 2.0, 0.1);
    for (c = 0; c < 2; ++c) {
        subsfm_refine_report_init(&rep[c]);
        ck_assert_int_eq(subsfm_refine_solve(Ro, To, Zo, NULL, NULL, &rep[c], NULL, s.x, R, T, NULL, X, NULL,
                                             NF, NP, c ? &old : &o, ws.ptr, sz),
                         SUBSFM_OK);
    }
    ck_assert(rep[0].final_cost == rep[1].final_cost);
    ck_assert_int_eq(rep[1].termination, SUBSFM_REFINE_STOP_UNCERTAINTY);
    tu_free(&ws);
}
END_TEST

static Suite *refine_convergence_suite(void)
{
    Suite *s = suite_create("refine_convergence");
    TCase *tc = tcase_create("convergence");
    tcase_set_timeout(tc, 120);
    tcase_add_loop_test(tc, calibrated_converged_start_returns_at_once, 0, 2);
    tcase_add_loop_test(tc, calibrated_start_one_step_away_moves_to_the_optimum, 0, 2);
    tcase_add_loop_test(tc, chord_steps_reach_the_same_minimum, 0, 4);
    tcase_add_test(tc, projective_converged_start_returns_at_once);
    tcase_add_loop_test(tc, statistical_stop_stays_within_its_tolerance, 0, 4);
    tcase_add_test(tc, statistical_stop_leaves_exact_fits_and_robust_losses);
    tcase_add_test(tc, uncertainty_tolerance_option);
    suite_add_tcase(s, tc);
    return s;
}

int main(void) { return tu_run_suite(refine_convergence_suite()); }
