/* sb_select.c - the motion type of a solve with motion = AUTO (paper 000,
 * section 3.4, and the driver's safeguards), as a contest of candidates.
 *
 * A candidate (sb_candidate, sb_driver.h) is one run of Algorithm 1 for a
 * motion type and method: its kind (why it runs), its outcome, its residual
 * and where its solution lives (pb->w, or the saved slot while another
 * candidate runs). sf_sb_choose_motion runs them in this order:
 *   1. FIRST_GUESS   the type the singular values at the starting rotations
 *                    show (with the planar restarts, solve_with_restarts);
 *   2. REDETECTED    the type the converged singular values show, when it
 *                    differs (or the first guess failed);
 *   3. LINEAR_RECHECK a planar answer that misfits (or whose noise level is
 *                    unknown) re-solved as linear motion, kept when its
 *                    converged s2 is within the noise (method AUTO);
 *   4. ANY_TYPE      when the detected types failed: every type the frame
 *                    count allows, the smallest residual (method AUTO);
 *      OTHER_TYPE    else, when the answer misfits (residual above SB_MISFIT
 *                    sigma_hat): the other types, kept by sb_keep_better.
 * RESTART candidates come from solve_with_restarts for a misfitting planar
 * solve. The forced path (sf_sb_solve_forced) is one FORCED candidate with
 * its restarts.
 *
 * Extension point (issue 11: a projective-upgrade start, refined candidates,
 * a model-selection criterion): a new kind of candidate is a new
 * sb_candidate_kind and a function here that runs it into pb->w and fills an
 * sb_candidate (run_candidate shows how), called from sf_sb_choose_motion
 * between the steps above; the choosing rule is sb_keep_better alone, which a
 * criterion (an information criterion, a cost after refinement) replaces. The
 * driver (sb_solve.c) sees only sf_sb_choose_motion / sf_sb_solve_forced and
 * the winner they leave in pb->w: it needs no change. Every candidate's
 * solution must be left in pb->w or restored from the saved slot
 * (save_solution), and sigma_hat is the one of the last detection (what the
 * report and the far-point check use; a rejected linear re-check restores the
 * planar answer's). */
#include "smallbase/sb_driver.h"
#include <math.h>
#include <string.h>

/* Whether a candidate (residual r, converged c) beats the best so far: the
 * smaller residual, except that a converged solution beats one that hit the
 * iteration limit unless its residual is more than SB_CONVERGED_MARGIN times
 * larger (an over-parameterised model - general motion on near-planar
 * tracks - can wander along a flat valley without converging, a hair below
 * the residual of the right model: corridor window 6 of tests/python). */
#define SB_CONVERGED_MARGIN 1.1

/* The rules of sb_keep_better: the residual alone, or with the margin above. */
enum { SB_RULE_RESIDUAL = 0, SB_RULE_CONVERGED_MARGIN = 1 };

/* 1 when cand (a usable solution: status OK, every inverse depth positive and
 * finite) beats best under the rule; then *best := *cand. An empty best
 * (status not OK) is beaten by any usable candidate. */
static int sb_keep_better(sb_candidate *best, const sb_candidate *cand, int rule)
{
    int better;
    const double r = cand->residual, b = best->residual;
    const int c = cand->outcome.converged, bc = best->outcome.converged;
    if (cand->status != SUBSFM_OK) return 0;
    if (best->status != SUBSFM_OK) better = rule == SB_RULE_RESIDUAL ? r < b : 1;
    else if (rule == SB_RULE_RESIDUAL) better = r < b;
    else if (c && !bc) better = r <= SB_CONVERGED_MARGIN * b;
    else if (!c && bc) better = SB_CONVERGED_MARGIN * r < b;
    else better = r < b;
    if (better) *best = *cand;
    return better;
}

/* Copies the solution in pb->w to the saved slot (to_saved = 1) or back. */
static void save_solution(sb_work *w, int nf, int n, int np, int to_saved)
{
    if (to_saved) {
        memcpy(w->saved_R, w->R, sizeof(double) * 9 * (size_t)nf);
        memcpy(w->saved_T, w->T, sizeof(double) * 3 * (size_t)n);
        memcpy(w->saved_zeta, w->zeta, sizeof(double) * np);
    } else {
        memcpy(w->R, w->saved_R, sizeof(double) * 9 * (size_t)nf);
        memcpy(w->T, w->saved_T, sizeof(double) * 3 * (size_t)n);
        memcpy(w->zeta, w->saved_zeta, sizeof(double) * np);
    }
}

/* The reprojection RMS of the solution in pb->w. */
static double current_residual(const sb_problem *pb)
{
    return sf_sb_reprojection_rms(pb->x, pb->np, pb->nf, pb->w.R, pb->w.T, pb->w.zeta);
}

/* Runs Algorithm 1 for (motion, method) into pb->w and describes it in *c
 * (status, outcome, residual; the status is SUBSFM_ERR_NO_CONVERGENCE-like
 * "unusable" when an inverse depth is not positive: see usable). */
static void run_candidate(sb_problem *pb, sb_candidate *c, int kind, int motion, int method, int start_ready)
{
    c->kind = kind;
    c->motion = motion;
    c->method = method;
    c->slot = SB_SLOT_CURRENT;
    c->status = sf_sb_iterate(pb, motion, method, &c->outcome, start_ready);
    c->residual = c->status == SUBSFM_OK ? current_residual(pb) : HUGE_VAL;
}

/* A candidate the contests may keep: run, and every inverse depth positive. */
static void require_positive_depths(sb_candidate *c, const sb_problem *pb)
{
    if (c->status == SUBSFM_OK && !sf_all_positive_finite(pb->w.zeta, pb->np)) c->status = SUBSFM_ERR_DEGENERATE;
}

/* sigma_hat: noise_sigma, or the RMS entry of the part of H D W beyond rank
 * 3 (s4..s_kmin), or 0 when neither is available. */
double sf_sb_noise_level(const double *s, int kmin, int np, int n, double noise_sigma)
{
    double sum = 0.0, dof;
    int j;
    if (noise_sigma > 0.0) return noise_sigma;
    if (kmin < 4) return 0.0;
    for (j = 3; j < kmin; ++j) sum += s[j] * s[j];
    dof = (double)(2 * np - 3 - 3) * (double)(n - 3);
    /* floor: the factorization does not resolve singular values below about
     * 1e-8 s1 (noise-free data): they are not evidence of a further dimension */
    return dof > 0.0 ? fmax(sqrt(sum / dof), 1e-7 * s[0]) : 0.0;
}

static int detect_motion(const double *s_all, int kmin, int np, int n, const subsfm_sb_options *o,
                         double *sigma_out)
{
    double sigma = sf_sb_noise_level(s_all, kmin, np, n, o->noise_sigma);
    double edge = sqrt(2.0 * np - 3.0) + sqrt((double)n);
    /* H D W has only kmin = min(2np-3, nf-1) singular values: s2, s3 are 0
     * past them (with nf = 2 or 3 the workspace beyond s[kmin-1] is not ours to read). */
    double s1 = s_all[0], s2 = kmin > 1 ? s_all[1] : 0.0, s3 = kmin > 2 ? s_all[2] : 0.0;
    int motion;
    *sigma_out = sigma;
    if (sigma > 0.0) {
        if (s3 > o->general_threshold * sigma * edge) motion = SUBSFM_MOTION_GENERAL;
        else if (s2 > o->planar_threshold * sigma * edge) motion = SUBSFM_MOTION_PLANAR;
        else motion = SUBSFM_MOTION_LINEAR;
    } else {
        /* the paper's ratio rule (section 3.4) */
        if (s2 > 0.0 && s3 / s2 >= 0.1) motion = SUBSFM_MOTION_GENERAL;
        else if (!(s1 > 0.0) || s2 / s1 < 0.1) motion = SUBSFM_MOTION_LINEAR;
        else motion = SUBSFM_MOTION_PLANAR;
    }
    while (n + 1 < sf_sb_min_frames(motion)) motion = motion == SUBSFM_MOTION_GENERAL ? SUBSFM_MOTION_PLANAR : SUBSFM_MOTION_LINEAR;
    return motion;
}

/* The motion type the current singular values show (section 3.4, with the
 * noise edge); *sigma := the noise level used. */
static int detect_current(const sb_problem *pb, double *sigma)
{
    return detect_motion(pb->w.s, pb->kmin, pb->np, pb->n, &pb->o, sigma);
}

/* A planar solve can settle in a wrong basin on real data (measured: on the
 * corridor's 5-frame windows 2, 3, 5 and 6 the hybrid solve ended at 3-4.4 px
 * instead of 0.5 px for 3 to 5 of 8 seeds, the seed setting the phase of the
 * cone of b's). When a converged planar solution re-projects worse than
 * SB_MISFIT times the noise level (known from s4 and beyond: nf >= 5, or the
 * caller's noise_sigma), it is solved again from SB_PLANAR_RESTARTS other
 * phases (RESTART candidates) and the smallest residual is kept (6 restarts:
 * 55 of those 56 window-seed pairs reach 0.5 px; 3 restarts: 53: the default
 * of opts->planar_restarts). A restart may take half of max_iterations (a
 * good basin converged in 21-40 of 100 on those windows), all of them
 * together twice max_iterations, so a misfitting window costs at most about
 * three single solves (without that budget an intersection solve of a
 * corridor window that never fits ran 7 x 100 iterations: 44 s). */
#define SB_RESTART_MIN_ITERATIONS 5
static subsfm_status solve_with_restarts(sb_problem *pb, sb_candidate *best, int kind, int motion, int method,
                                         int start_ready)
{
    sb_work *w = &pb->w;
    const int np = pb->np, nf = pb->nf, n = pb->n;
    const uint64_t seed = pb->o.seed;
    const int max_iterations = pb->o.max_iterations;
    int budget = 2 * max_iterations; /* of all restarts; each at most max_iterations / 2 */
    double sigma;
    int k;
    subsfm_status st;
    run_candidate(pb, best, kind, motion, method, start_ready);
    if (best->status != SUBSFM_OK || motion != SUBSFM_MOTION_PLANAR) return best->status;
    if ((st = sf_sb_factor_current(pb, 1)) != SUBSFM_OK) return st;
    sigma = sf_sb_noise_level(w->s, pb->kmin, np, n, pb->o.noise_sigma);
    if (!(sigma > 0.0) || best->residual <= SB_MISFIT * sigma) return SUBSFM_OK;
    save_solution(w, nf, n, np, 1);
    best->slot = SB_SLOT_SAVED;
    for (k = 1; k <= pb->o.planar_restarts && best->residual > SB_MISFIT * sigma &&
                budget >= SB_RESTART_MIN_ITERATIONS; ++k) {
        sb_candidate trial;
        pb->o.seed = seed + (uint64_t)k * UINT64_C(0x9E3779B97F4A7C15); /* another phase */
        pb->o.max_iterations = budget < max_iterations / 2 ? budget : max_iterations / 2;
        if (pb->o.max_iterations < SB_RESTART_MIN_ITERATIONS) break;
        run_candidate(pb, &trial, SB_CAND_RESTART, motion, method, 0);
        budget -= trial.status == SUBSFM_OK ? trial.outcome.iterations : pb->o.max_iterations;
        require_positive_depths(&trial, pb);
        if (sb_keep_better(best, &trial, SB_RULE_CONVERGED_MARGIN)) {
            best->kind = kind; /* a restart of the same candidate */
            save_solution(w, nf, n, np, 1);
        }
    }
    pb->o.seed = seed;
    pb->o.max_iterations = max_iterations;
    save_solution(w, nf, n, np, 0);
    best->slot = SB_SLOT_CURRENT;
    best->status = SUBSFM_OK;
    return SUBSFM_OK;
}

/* The detected model must also fit: a solution whose reprojection residual
 * exceeds SB_MISFIT times the noise level is the wrong motion type, typically
 * when the T = 0 rotations of the first guess showed directions that are not
 * there (seen in about 1% of noise-free linear scenes). Then every other type
 * the frame count allows is solved (OTHER_TYPE candidates) and sb_keep_better
 * keeps the one with the smallest residual, a converged one preferred. */
static subsfm_status misfit_fallback(sb_problem *pb, sb_candidate *best)
{
    sb_work *w = &pb->w;
    const int np = pb->np, nf = pb->nf, n = pb->n;
    const int detected = best->motion;
    double sigma;
    int m;
    subsfm_status st = sf_sb_factor_current(pb, 1);
    if (st != SUBSFM_OK) return st;
    sigma = sf_sb_noise_level(w->s, pb->kmin, np, n, pb->o.noise_sigma);
    best->residual = current_residual(pb);
    if (!(sigma > 0.0) || best->residual <= SB_MISFIT * sigma) return SUBSFM_OK;
    save_solution(w, nf, n, np, 1);
    for (m = SUBSFM_MOTION_GENERAL; m <= SUBSFM_MOTION_LINEAR; ++m) {
        sb_candidate cand;
        if (m == detected || nf < sf_sb_min_frames(m)) continue;
        run_candidate(pb, &cand, SB_CAND_OTHER_TYPE, m, sf_sb_method_for_motion(m, SUBSFM_SB_METHOD_AUTO, np), 0);
        require_positive_depths(&cand, pb);
        if (sb_keep_better(best, &cand, SB_RULE_CONVERGED_MARGIN)) save_solution(w, nf, n, np, 1);
    }
    save_solution(w, nf, n, np, 0);
    return SUBSFM_OK;
}

/* The solvers of the detected types failed (with `failure`): every motion
 * type the frame count allows (ANY_TYPE candidates), the smallest residual. */
static subsfm_status any_type(sb_problem *pb, sb_candidate *best, subsfm_status failure)
{
    sb_work *w = &pb->w;
    const int np = pb->np, nf = pb->nf, n = pb->n;
    sb_candidate found;
    int m;
    subsfm_status st = failure;
    found.status = failure;
    found.residual = HUGE_VAL;
    for (m = SUBSFM_MOTION_GENERAL; m <= SUBSFM_MOTION_LINEAR; ++m) {
        sb_candidate cand;
        if (nf < sf_sb_min_frames(m)) continue;
        run_candidate(pb, &cand, SB_CAND_ANY_TYPE, m, sf_sb_method_for_motion(m, SUBSFM_SB_METHOD_AUTO, np), 0);
        st = cand.status;
        require_positive_depths(&cand, pb);
        if (sb_keep_better(&found, &cand, SB_RULE_RESIDUAL)) save_solution(w, nf, n, np, 1);
    }
    if (found.status != SUBSFM_OK) return st != SUBSFM_OK ? st : failure;
    save_solution(w, nf, n, np, 0);
    *best = found;
    return SUBSFM_OK;
}

/* A planar answer may be linear motion whose first rotations left a second
 * direction in H D W (measured: 2% of linear scenes at tau 0.2-0.3, 1 px):
 * the linear solver's answer (LINEAR_RECHECK) is kept when its converged s2
 * is within the noise; else the planar answer is restored.
 * The re-check runs only when the planar answer does not fit: with a noise
 * level known (noise_sigma, or s4.. at nf >= 5) and the planar residual
 * within SB_MISFIT sigma_hat, s2 above the noise edge says the second
 * direction is there and the residual that the planar model suffices. H
 * removes the rotational flow to first order, so the linear solver's
 * rotations move s2 only at second order: on 1200 planar scenes (20 points,
 * nf 5 and 8) every re-check of a fitting planar answer was rejected, and on
 * 7200 linear scenes (nf 3-8, tau 0.1-0.6, 1-2 px) the re-check changed the
 * answer 11 times, 10 of them after a misfitting planar answer (residual
 * 8-25 sigma_hat), once at s2 1.001x the edge (both answers fit). On planar
 * scenes the linear solver does not converge: at 10^4 points it ran 100
 * iterations (2.8 s, 4x the planar solve) before this test. */
static int planar_answer_fits(const sb_candidate *best, double sigma)
{
    return sigma > 0.0 && best->residual <= SB_MISFIT * sigma;
}

static void linear_recheck(sb_problem *pb, sb_candidate *best, double *sigma)
{
    sb_work *w = &pb->w;
    sb_candidate lin;
    int detected;
    const double planar_sigma = *sigma;
    if (planar_answer_fits(best, *sigma)) return;
    save_solution(w, pb->nf, pb->n, pb->np, 1);
    run_candidate(pb, &lin, SB_CAND_LINEAR_RECHECK, SUBSFM_MOTION_LINEAR, SUBSFM_SB_METHOD_LINEAR, 0);
    if (lin.status == SUBSFM_OK) lin.status = sf_sb_factor_current(pb, 1);
    detected = lin.status == SUBSFM_OK ? detect_current(pb, sigma) : SUBSFM_MOTION_AUTO;
    if (detected == SUBSFM_MOTION_LINEAR) {
        *best = lin;
    } else {
        /* the planar answer and its noise level (the report's, the far-point check's) */
        save_solution(w, pb->nf, pb->n, pb->np, 0);
        *sigma = planar_sigma;
    }
}

subsfm_status sf_sb_choose_motion(sb_problem *pb, sb_candidate *best, double *sigma)
{
    const int np = pb->np, method_auto = pb->o.method == SUBSFM_SB_METHOD_AUTO;
    int guess = detect_current(pb, sigma), again;
    subsfm_status st = solve_with_restarts(pb, best, SB_CAND_FIRST_GUESS, guess,
                                           sf_sb_method_for_motion(guess, pb->o.method, np), 1);
    if (st == SUBSFM_OK) {
        st = sf_sb_factor_current(pb, 1);
        if (st != SUBSFM_OK) return st;
    }
    again = st == SUBSFM_OK ? detect_current(pb, sigma) : SUBSFM_MOTION_AUTO;
    if (again != guess) {
        /* the converged singular values disagree with the first guess (or its
         * solver failed): solve once more with the type they show */
        if (again == SUBSFM_MOTION_AUTO) again = guess == SUBSFM_MOTION_GENERAL ? SUBSFM_MOTION_PLANAR : SUBSFM_MOTION_LINEAR;
        st = solve_with_restarts(pb, best, SB_CAND_REDETECTED, again, sf_sb_method_for_motion(again, pb->o.method, np), 0);
    }
    if (st == SUBSFM_OK && best->motion == SUBSFM_MOTION_PLANAR && method_auto) linear_recheck(pb, best, sigma);
    if (!method_auto) return st;
    return st != SUBSFM_OK ? any_type(pb, best, st) : misfit_fallback(pb, best);
}

subsfm_status sf_sb_solve_forced(sb_problem *pb, int motion, sb_candidate *best)
{
    return solve_with_restarts(pb, best, SB_CAND_FORCED, motion,
                               sf_sb_method_for_motion(motion, pb->o.method, pb->np), 1);
}
