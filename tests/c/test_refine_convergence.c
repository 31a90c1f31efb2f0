/* test_refine_convergence.c - Check suite for the refinement's stopping
 * rules (issue 12): a start at the optimum is recognised in one Jacobian and
 * one damped step (the report's iterations <= 2), a start one small step
 * from the optimum still moves to it, calibrated (general and planar) and
 * projective; the engine's chord steps (lm.c) reach the minimum the damped
 * steps alone reach. The optimum is the solver's own answer from a perturbed start
 * at 1 px noise; its points X are passed back (depths Z alone would put X_p
 * on frame 0's observed ray, not at the optimum). */
#include "testutil.h"
#include "test_refine_scenes.h"
#include "refine/refine.h"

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

static Suite *refine_convergence_suite(void)
{
    Suite *s = suite_create("refine_convergence");
    TCase *tc = tcase_create("convergence");
    tcase_set_timeout(tc, 120);
    tcase_add_loop_test(tc, calibrated_converged_start_returns_at_once, 0, 2);
    tcase_add_loop_test(tc, calibrated_start_one_step_away_moves_to_the_optimum, 0, 2);
    tcase_add_loop_test(tc, chord_steps_reach_the_same_minimum, 0, 4);
    tcase_add_test(tc, projective_converged_start_returns_at_once);
    suite_add_tcase(s, tc);
    return s;
}

int main(void) { return tu_run_suite(refine_convergence_suite()); }
