/* sb_pipeline.c - the default solve of subsfm_sb_solve (motion and method
 * AUTO, select = 1): DESIGN.md "The default solve", issue 11.
 *   1. starts: the small-baseline iteration forced to each motion type the
 *      window allows (general for nf >= 4, planar for nf >= 3,
 *      linear), and the rotation-only fit;
 *   2. fits: every start refined on the re-projection error without
 *      constraints (the general model; for nf = 3 it is the planar one), the
 *      planar starts and the best general answer refined in the plane, the
 *      linear and rotation-only models fitted by alternation (sb_select_fit.c);
 *   3. selection: the motion type with the smallest GRIC
 *      (sb_select_criterion.c), the noise variance estimated from the fits;
 *   4. the answer: rotation only when detected, else the unconstrained
 *      re-projection optimum (the translation model of least F; the minimax
 *      answer, sb_select_criterion.c);
 *   5. the report: the residual, the chosen type with its margin over the
 *      runner-up, the stages that ran, the cost before and after.
 * The forced sub-solves go through sf_sb_solve_paper (select = 0; no recursion) and
 * the refinements through subsfm_refine_solve, on one shared sub-workspace. */
#include "smallbase/sb_select.h"
#include "smallbase/sb_internal.h"
#include <math.h>
#include <string.h>

#define PIPE_DEFAULT_ROUNDS 10   /* alternation rounds of the linear and rotation fits */
#define PIPE_MAX_COORDINATE 1e4  /* as subsfm_sb_solve: a ray at 90 degrees */
/* Noise variance floor (noise-free data). It must sit well above the rounding
 * level of the candidates' fits, so that their residual terms e_p / s2 stay far
 * below PIPE_GRIC_TIE and a tie is decided by the rule, not by rounding:
 * noise-free fits after PIPE_SCOUT_STEPS steps cost 4e-27 .. 4e-21 (the 12
 * windows of test_smallbase_select's noise_free case, x86-64), so at 1e-16
 * all residual terms sum to < 4e-5; at 1e-24 they reached 0.004 .. 3600, and
 * the planar-against-general difference of the 4-frame planar window (one
 * parameter apart) less log(2 nf np) was 1.9e-6 on x86-64 and above the 1e-3
 * band on arm64 (FMA rounding: general chosen); at 1e-16 it is -1.8e-15.
 * 1e-16 is sigma 1e-8 in normalised units, 1e-5 px at f = 1000 px. */
#define PIPE_S2_FLOOR 1e-16
#define PIPE_HYBRID_MAX_POINTS 60 /* planar start by HYBRID up to this many points */
#define PIPE_UNEXPLAINED_SHARE 0.05 /* misfit: this share of the tracks (and 3) beyond the noise's 0.999 quantile */
#define PIPE_SCOUT_STEPS 4        /* refinement steps of every start before the best goes on */
/* The starts only seed the refinement: iterated to a change of 1e-3 (rad, and
 * relative in T and 1/Z), not to the caller's tolerance, when a refinement
 * follows (20 x 8 scenes: 56.1M -> 40.9M instructions, the same answers). */
#define PIPE_START_TOLERANCE 1e-3
/* ... and for a bounded number of iterations, without the planar restarts
 * (the other starts, the wide one among them, stand for other basins): a
 * start that has not settled by then is still a seed. The unsettled starts
 * were the cost of the real windows: the LINEAR_MOTION planar start of
 * corridor 1-5 ran 300 iterations over 5 restarts, 1.9G of its 2.1G
 * instructions. Generated windows settle in 5-7 iterations, so the bound of
 * 10 binds only where a start does not settle. The planar start of a 3-frame
 * window is the unconstrained model's own start: 30 (at 20 the answer's
 * refinement of corridor 1-3 no longer converged in its 20 steps). With these
 * bounds the 56 windows' answers and the 20 x 8 scenes' are those of the
 * unbounded starts (docs/speed.md "The default solve"). */
#define PIPE_SEED_MAX_ITERATIONS 10
#define PIPE_START_MAX_ITERATIONS 30
/* The answer's refinement stops at a relative decrease of 1e-10; the planar
 * fit that only feeds GRIC (nf >= 4) at 1e-6: its F then sits within about
 * 1e-6 F ~ 1e-6 N s2 of the optimum's, far below GRIC's unit s2. */
#define PIPE_ANSWER_FTOL 1e-10
#define PIPE_DETECTION_FTOL 1e-6

/* Candidate slots. */
enum { SLOT_GENERAL, SLOT_PLANAR, SLOT_LINEAR, SLOT_WIDE, SLOT_ROTATION, SLOT_WORK,
       SLOT_BEST_GENERAL, SLOT_BEST_PLANAR, SLOT_BEST_LINEAR, SLOTS };

typedef struct pipe_work {
    sf_sb_candidate c[SLOTS];
    double *e;        /* np track costs */
    double *Z;        /* np depths of a sub-solve */
    double *wide;     /* the wide-baseline start's scratch */
    void *sub;        /* the sub-solves' and refinements' workspace */
    size_t sub_bytes;
} pipe_work;

static const int start_motion[3] = { SUBSFM_MOTION_GENERAL, SUBSFM_MOTION_PLANAR,
                                     SUBSFM_MOTION_LINEAR };

int sf_sb_pipeline_applies(const subsfm_sb_options *o)
{
    return o->select == 1 && o->motion == SUBSFM_MOTION_AUTO && o->method == SUBSFM_SB_METHOD_AUTO &&
           o->use_known_normal == 0;
}

/* The default solve runs for np <= SUBSFM_SB_DEFAULT_SOLVE_MAX_POINTS (its
 * refinement's workspace, about 2-4 KB per point, is kept for windows of
 * sparse tracks; dense tracks take the paper's detection path). */
int sf_sb_pipeline_applies_to(const subsfm_sb_options *o, int np)
{
    return sf_sb_pipeline_applies(o) && np <= SUBSFM_SB_DEFAULT_SOLVE_MAX_POINTS;
}

static void forced_options(subsfm_sb_options *f, const subsfm_sb_options *o, int motion, int nf,
                           int np)
{
    *f = *o;
    f->select = 0;
    f->motion = motion;
    if (o->refine_iterations > 0) {
        const int bound = nf == 3 && motion == SUBSFM_MOTION_PLANAR ? PIPE_START_MAX_ITERATIONS
                                                                    : PIPE_SEED_MAX_ITERATIONS;
        if (f->tolerance < PIPE_START_TOLERANCE) f->tolerance = PIPE_START_TOLERANCE;
        if (f->max_iterations > bound) f->max_iterations = bound;
        f->planar_restarts = 0;
    }
    /* the planar start: the hybrid method only for 3-frame windows of 9-60
     * points, where it is the main start of the (then planar) unconstrained
     * model; else the linear-motion algorithm on the two leading singular
     * vectors (O(np)), since the refinement in the plane follows (with
     * nf >= 4 it starts from the best general answer): hybrid cost 21M of the
     * 64.6M instructions of a 20 x 8 general scene; the same real-window,
     * stress and confusion tables without it (docs/smallbase.md) */
    if (motion == SUBSFM_MOTION_PLANAR && (np > PIPE_HYBRID_MAX_POINTS || np < 9 || nf >= 4))
        f->method = SUBSFM_SB_METHOD_LINEAR_MOTION;
}

static int start_allowed(int motion, int nf)
{
    if (motion == SUBSFM_MOTION_GENERAL) return nf >= 4;
    if (motion == SUBSFM_MOTION_PLANAR) return nf >= 3;
    return 1;
}

/* Bytes of the shared sub-workspace: the largest forced solve or refinement. */
static subsfm_status sub_bytes_needed(size_t *bytes, int nf, int np, const subsfm_sb_options *o)
{
    subsfm_refine_options ro;
    subsfm_sb_options f;
    size_t b;
    subsfm_status st;
    int k, planar;
    *bytes = 0;
    for (k = 0; k < 3; ++k) {
        if (!start_allowed(start_motion[k], nf)) continue;
        forced_options(&f, o, start_motion[k], nf, np);
        st = sf_sb_paper_workspace_size(&b, nf, np, &f);
        if (st != SUBSFM_OK) return st;
        if (b > *bytes) *bytes = b;
    }
    subsfm_refine_options_init(&ro);
    for (planar = 0; planar <= 1; ++planar) {
        ro.planar = planar;
        st = subsfm_refine_workspace_size(&b, nf, np, &ro);
        if (st == SUBSFM_ERR_BAD_SIZE) continue;   /* too few residuals: no refinement */
        if (st != SUBSFM_OK) return st;
        if (b > *bytes) *bytes = b;
    }
    return SUBSFM_OK;
}

static subsfm_status pipe_layout(sf_arena *a, pipe_work *w, int nf, int np, size_t sub_bytes)
{
    int s;
    for (s = 0; s < SLOTS; ++s) {
        memset(&w->c[s], 0, sizeof w->c[s]);
        w->c[s].R = sf_arena_doubles(a, 9 * (size_t)nf);
        w->c[s].T = sf_arena_doubles(a, 3 * (size_t)nf);
        w->c[s].X = sf_arena_doubles(a, 3 * (size_t)np);
        w->c[s].status = SUBSFM_ERR_NO_CONVERGENCE;
        w->c[s].cost = INFINITY;
    }
    w->e = sf_arena_doubles(a, (size_t)np);
    w->Z = sf_arena_doubles(a, (size_t)np);
    w->wide = sf_arena_doubles(a, sf_sb_wide_scratch_doubles(np));
    w->sub = sf_arena_bytes(a, sub_bytes, 1);
    w->sub_bytes = sub_bytes;
    return a->overflow ? SUBSFM_ERR_SIZE_OVERFLOW : SUBSFM_OK;
}

subsfm_status sf_sb_pipeline_workspace(size_t *bytes, int nf, int np, const subsfm_sb_options *o)
{
    sf_arena a;
    pipe_work w;
    size_t sub;
    subsfm_status st = sub_bytes_needed(&sub, nf, np, o);
    if (st != SUBSFM_OK) return st;
    sf_arena_measure(&a);
    st = pipe_layout(&a, &w, nf, np, sub);
    if (st != SUBSFM_OK) return st;
    *bytes = sf_arena_total(&a);
    return *bytes == SIZE_MAX ? SUBSFM_ERR_SIZE_OVERFLOW : SUBSFM_OK;
}

static void copy_candidate(sf_sb_candidate *dst, const sf_sb_candidate *src, int nf, int np)
{
    double *R = dst->R, *T = dst->T, *X = dst->X;
    memcpy(R, src->R, sizeof(double) * 9 * (size_t)nf);
    memcpy(T, src->T, sizeof(double) * 3 * (size_t)nf);
    memcpy(X, src->X, sizeof(double) * 3 * (size_t)np);
    *dst = *src;
    dst->R = R; dst->T = T; dst->X = X;
}

/* Keep-the-better rule: dst := src when src has an answer of lower cost. */
static void keep_better(sf_sb_candidate *dst, const sf_sb_candidate *src, int nf, int np)
{
    if (src->status >= 0 && src->cost < dst->cost) copy_candidate(dst, src, nf, np);
}

/* A statuses that says the input itself is unusable (every start would fail). */
static int input_error(subsfm_status st)
{
    return st == SUBSFM_ERR_NONFINITE || st == SUBSFM_ERR_DUPLICATE_POINTS ||
           st == SUBSFM_ERR_NO_MOTION || st == SUBSFM_ERR_BAD_OPTION ||
           st == SUBSFM_ERR_WORKSPACE_TOO_SMALL || st == SUBSFM_ERR_INTERNAL;
}

/* Stage 1: one small-baseline start per motion type, into the slot of that type. */
static subsfm_status run_start(pipe_work *w, subsfm_sb_report *sub_rep, int motion, int slot,
                               const double *x, int nf, int np, const double *R_init,
                               const subsfm_sb_options *o)
{
    sf_sb_candidate *c = &w->c[slot];
    subsfm_sb_options f;
    subsfm_status st;
    int p;
    forced_options(&f, o, motion, nf, np);
    subsfm_sb_report_init(sub_rep);
    st = sf_sb_solve_paper(c->R, c->T, w->Z, sub_rep, x, nf, np, R_init, &f, w->sub, w->sub_bytes);
    c->motion = motion;
    c->method = sub_rep->method;
    c->status = st == SUBSFM_ROTATION_ONLY ? SUBSFM_ERR_NO_CONVERGENCE : st;
    c->converged = sub_rep->converged;
    memcpy(c->normal, sub_rep->normal, sizeof c->normal);
    if (c->status < 0) return st;
    for (p = 0; p < np; ++p) {   /* X_p = Z_p (x_p, y_p, 1) */
        c->X[3 * p] = w->Z[p] * x[2 * p];
        c->X[3 * p + 1] = w->Z[p] * x[2 * p + 1];
        c->X[3 * p + 2] = w->Z[p];
    }
    c->cost = sf_sb_track_costs(w->e, x, nf, np, c->R, c->T, c->X);
    if (!isfinite(c->cost)) c->status = SUBSFM_ERR_POINT_AT_INFINITY;
    return st;
}

/* Stage 2: the calibrated refinement of `from` (planar: in the plane) into
 * the work slot; its cost is the refinement's F. */
static void refine_into_work(pipe_work *w, const sf_sb_candidate *from, int planar,
                             const double *x, int nf, int np, int iterations, double ftol)
{
    sf_sb_candidate *c = &w->c[SLOT_WORK];
    subsfm_refine_options ro;
    subsfm_refine_report rr;
    subsfm_status st;
    c->status = SUBSFM_ERR_NO_CONVERGENCE;
    c->cost = INFINITY;
    if (from->status < 0) return;
    subsfm_refine_options_init(&ro);
    subsfm_refine_report_init(&rr);
    ro.max_iterations = iterations;
    ro.planar = planar;
    ro.function_tolerance = ftol;
    ro.uncertainty_tolerance = 0.0; /* the exact optimum (the answer's contract, GRIC's fits) */
    st = subsfm_refine_solve(c->R, c->T, w->Z, c->X, planar ? c->normal : NULL, &rr, NULL, x,
                             from->R, from->T, NULL, from->X, planar && from->motion == SUBSFM_MOTION_PLANAR ? from->normal : NULL,
                             nf, np, &ro, w->sub, w->sub_bytes);
    if (st < 0) return;
    c->motion = planar ? SUBSFM_MOTION_PLANAR : SUBSFM_MOTION_GENERAL;
    c->method = from->method;
    c->converged = rr.termination != SUBSFM_REFINE_STOP_MAX_ITERATIONS;
    if (!planar) memset(c->normal, 0, sizeof c->normal);
    c->cost = sf_sb_track_costs(w->e, x, nf, np, c->R, c->T, c->X);
    c->status = isfinite(c->cost) ? SUBSFM_OK : SUBSFM_ERR_POINT_AT_INFINITY;
}

/* Stage 2 for every model: the best fit of each in its slot. */
static void fit_models(pipe_work *w, const double *x, int nf, int np, int iterations)
{
    sf_sb_candidate *bg = &w->c[SLOT_BEST_GENERAL], *bp = &w->c[SLOT_BEST_PLANAR];
    sf_sb_candidate *bl = &w->c[SLOT_BEST_LINEAR], *work = &w->c[SLOT_WORK];
    int k;
    if (iterations == 0) {   /* the bare algebraic answers */
        keep_better(bg, &w->c[SLOT_GENERAL], nf, np);
        keep_better(bp, &w->c[SLOT_PLANAR], nf, np);
        keep_better(bl, &w->c[SLOT_LINEAR], nf, np);
        keep_better(bg, &w->c[SLOT_WIDE], nf, np);
        return;
    }
    /* the general model from every start (the wide-baseline one last), a few
     * steps each (the losers stop early), then the best one to the end */
    for (k = 0; k <= SLOT_WIDE; ++k) {
        refine_into_work(w, &w->c[k], 0, x, nf, np,
                         iterations < PIPE_SCOUT_STEPS ? iterations : PIPE_SCOUT_STEPS, PIPE_ANSWER_FTOL);
        keep_better(bg, work, nf, np);
    }
    if (iterations > PIPE_SCOUT_STEPS && bg->status >= 0) {
        refine_into_work(w, bg, 0, x, nf, np, iterations, PIPE_ANSWER_FTOL);
        keep_better(bg, work, nf, np);
    }
    if (nf >= 4) {               /* the planar model from the best general answer */
        refine_into_work(w, bg, 1, x, nf, np, iterations, PIPE_DETECTION_FTOL);
        keep_better(bp, work, nf, np);
        if (bp->status < 0) {     /* (or from its own start) */
            refine_into_work(w, &w->c[SLOT_PLANAR], 1, x, nf, np, iterations, PIPE_DETECTION_FTOL);
            keep_better(bp, work, nf, np);
        }
    }
    for (k = 0; k < 2; ++k) {    /* the linear model from its start and from the best */
        const sf_sb_candidate *from = k == 0 ? &w->c[SLOT_LINEAR] : bg;
        if (from->status < 0) continue;
        copy_candidate(work, from, nf, np);
        work->motion = SUBSFM_MOTION_LINEAR;
        sf_sb_fit_alternating(work, x, nf, np, PIPE_DEFAULT_ROUNDS);
        work->status = isfinite(work->cost) ? SUBSFM_OK : SUBSFM_ERR_NO_CONVERGENCE;
        keep_better(bl, work, nf, np);
    }
}

/* The fit of each model (+inf where none): for nf = 3 the general
 * refinement is the planar model. */
static void model_fits(const sf_sb_candidate *const best[SF_SB_MODELS], double fits[SF_SB_MODELS])
{
    int m;
    for (m = 0; m < SF_SB_MODELS; ++m)
        fits[m] = best[m] != NULL && best[m]->status >= 0 ? best[m]->cost : INFINITY;
}

/* Stage 3: GRIC of every fitted model detects rotation only; among the
 * translation models the answer is the one of least expected error
 * (sf_sb_choose_model, sb_select_criterion.c). */
static void select_model(sf_sb_choice *ch, pipe_work *w, const sf_sb_candidate *const best[SF_SB_MODELS],
                         const double *x, int nf, int np, double noise_sigma)
{
    double fits[SF_SB_MODELS], g[SF_SB_MODELS];
    int m;
    model_fits(best, fits);
    ch->s2 = noise_sigma > 0.0 ? noise_sigma * noise_sigma : sf_sb_noise_variance(fits, nf, np);
    if (!(ch->s2 > PIPE_S2_FLOOR)) ch->s2 = PIPE_S2_FLOOR;
    for (m = 0; m < SF_SB_MODELS; ++m) {
        g[m] = INFINITY;
        if (m < SUBSFM_MOTION_GENERAL || !isfinite(fits[m])) continue;
        sf_sb_track_costs(w->e, x, nf, np, best[m]->R, best[m]->T, best[m]->X);
        g[m] = sf_sb_gric(w->e, nf, np, m, ch->s2);
    }
    sf_sb_choose_model(ch, g, fits, nf, np);
}

/* The noise level an answer is judged against: the caller's noise_sigma, 0
 * (no judgement) without it. Measured and not used (docs/smallbase.md): the
 * RMS of s4.. of H D W at a small-baseline start is 2-3x below the noise the
 * re-projection optimum leaves on real windows, and so is the robust level
 * of the answer's own track costs (median_p e_p / median(chi2_{2nf-3})): the
 * real windows' residuals are heavy-tailed, and either level would qualify
 * 49 of the 56 corridor and model-house windows, correct answers among them. */
static double data_noise_level(const subsfm_sb_options *o)
{
    return o->noise_sigma > 0.0 ? o->noise_sigma : 0.0;
}

/* Tracks whose cost e_p (any order) lies beyond the 0.999 quantile of
 * level^2 chi2_q, q = 2 nf - 3: under the noise level, about one in a
 * thousand tracks of a correct answer. */
static int unexplained_tracks(const double *e, int nf, int np, double level)
{
    double bound = level * level * sf_sb_chi2_quantile_999(2.0 * nf - 3.0);
    int p, count = 0;
    for (p = 0; p < np; ++p) count += e[p] > bound;
    return count;
}

/* A misfit by the tracks: at least 3 and PIPE_UNEXPLAINED_SHARE of them
 * unexplained (under Gaussian noise 3 of 20 has probability ~1e-6). */
static int too_many_unexplained(int count, int np)
{
    return count >= 3 && count >= PIPE_UNEXPLAINED_SHARE * np;
}

/* Whether candidate c leaves residuals above SUBSFM_SB_OK_RESIDUAL_FACTOR
 * times the data's noise level (level > 0): its RMS image distance
 * sqrt(F / (nf - 1) np), as the report's residual (frame 0's share of F
 * counted: a bound from above). */
static int misfits(const sf_sb_candidate *c, double level, int nf, int np)
{
    return level > 0.0 && !(sqrt(c->cost / ((double)(nf - 1) * np)) <= SUBSFM_SB_OK_RESIDUAL_FACTOR * level);
}

/* When every track misfits every model (all costs capped in GRIC), the
 * simplest model wins the criterion by its structure count alone: rotation
 * only is then no finding. The answer is the translation model of lowest F
 * instead, reported as a misfit. */
static void best_fitting_translation(sf_sb_choice *ch, const sf_sb_candidate *const best[SF_SB_MODELS])
{
    double lowest = INFINITY;
    int m, pick = 0;
    for (m = SUBSFM_MOTION_GENERAL; m < SUBSFM_MOTION_ROTATION; ++m)
        if (best[m] != NULL && best[m]->status >= 0 && best[m]->cost < lowest) {
            lowest = best[m]->cost;
            pick = m;
        }
    if (pick == 0) return;
    ch->runner_up = ch->motion;
    ch->motion = ch->answer = pick;
    ch->margin = 0.0;   /* the criterion does not support it */
}

/* The unit normal of a planar answer, its largest-magnitude component
 * positive (the report's convention): the refinement's, or for nf = 3 (the
 * unconstrained fit) T^1 x T^2. */
static void plane_normal(double n[3], const sf_sb_candidate *c, int nf)
{
    double len;
    int a, big = 0;
    if (sf_norm3(c->normal) > 0.0 || nf < 3) {
        memcpy(n, c->normal, 3 * sizeof(double));
    } else {
        sf_cross3(n, c->T + 3, c->T + 6);
    }
    len = sf_norm3(n);
    if (!(len > 0.0)) { n[0] = n[1] = n[2] = 0.0; return; }
    for (a = 1; a < 3; ++a)
        if (fabs(n[a]) > fabs(n[big])) big = a;
    if (n[big] < 0.0) len = -len;
    for (a = 0; a < 3; ++a) n[a] /= len;
}

/* The report's fields of the answer model's own small-baseline start
 * (when it gave one) and of the answer. */
static void report_start(subsfm_sb_report *rep, const sf_sb_candidate *start,
                         const subsfm_sb_report *sr, const sf_sb_candidate *chosen)
{
    rep->method = chosen->method;
    if (start->status >= 0) {
        memcpy(rep->singular_values, sr->singular_values, sizeof rep->singular_values);
        rep->iterations = sr->iterations;
        rep->far_points = sr->far_points;
        rep->method = sr->method;
    }
    rep->cost_before = start->status >= 0 ? start->cost : chosen->cost;
    rep->converged = chosen->converged;
}

/* Outputs in the library's convention: mean(Z) = 1, T with that scale. */
static subsfm_status write_answer(double *R, double *T, double *Z, const sf_sb_candidate *c,
                                  int nf, int np)
{
    double mean = 0.0;
    int i, p;
    for (p = 0; p < np; ++p) {
        if (!(c->X[3 * p + 2] > 0.0)) return SUBSFM_ERR_POINT_AT_INFINITY;
        mean += c->X[3 * p + 2] / np;
    }
    memcpy(R, c->R, sizeof(double) * 9 * (size_t)nf);
    sf_mat3_identity(R);
    for (i = 0; i < 3 * nf; ++i) T[i] = i < 3 ? 0.0 : c->T[i] / mean;
    for (p = 0; p < np; ++p) Z[p] = c->X[3 * p + 2] / mean;
    return SUBSFM_OK;
}

static int coordinates_in_range(const double *x, int nf, int np)
{
    size_t k, count = 2 * (size_t)nf * np;
    for (k = 0; k < count; ++k)
        if (!(fabs(x[k]) <= PIPE_MAX_COORDINATE)) return isfinite(x[k]) ? 0 : 1;
    return 1;
}

subsfm_status sf_sb_pipeline_solve(double *R, double *T, double *Z, subsfm_sb_report *report,
                                   const double *x, int nf, int np, const double *R_init,
                                   const subsfm_sb_options *o, void *workspace,
                                   size_t workspace_size)
{
    pipe_work w;
    sf_arena a;
    subsfm_sb_report sub_rep[3], rep;
    const sf_sb_candidate *best[SF_SB_MODELS] = { NULL, NULL, NULL, NULL, NULL };
    const sf_sb_candidate *chosen;
    sf_sb_choice ch;
    size_t needed, sub;
    subsfm_status st, first_error = SUBSFM_OK;
    int k, stages = 0, iterations = o->refine_iterations, rotation_seen = 0;
    double level;

    st = sub_bytes_needed(&sub, nf, np, o);
    if (st != SUBSFM_OK) return st;
    st = sf_sb_pipeline_workspace(&needed, nf, np, o);
    if (st != SUBSFM_OK) return st;
    st = sf_workspace_check(workspace, workspace_size, needed);
    if (st != SUBSFM_OK) return st;
    sf_arena_init(&a, workspace, workspace_size);
    st = pipe_layout(&a, &w, nf, np, sub);
    if (st != SUBSFM_OK || a.exhausted) return SUBSFM_ERR_INTERNAL;

    /* 1. starts */
    for (k = 0; k < 3; ++k) subsfm_sb_report_init(&sub_rep[k]);
    for (k = 2; k >= 0; --k) {   /* linear first: its input checks are the cheapest */
        if (!start_allowed(start_motion[k], nf)) continue;
        st = run_start(&w, &sub_rep[k], start_motion[k], k, x, nf, np, R_init, o);
        if (input_error(st)) return st;
        if (st == SUBSFM_ROTATION_ONLY) rotation_seen = 1;
        if (st < 0 && first_error == SUBSFM_OK) first_error = st;
        stages |= k == 0 ? SUBSFM_SB_STAGE_GENERAL : k == 1 ? SUBSFM_SB_STAGE_PLANAR
                                                            : SUBSFM_SB_STAGE_LINEAR;
    }
    if (!coordinates_in_range(x, nf, np)) return SUBSFM_ERR_POINT_AT_INFINITY;
    if (sf_sb_rotation_candidate(&w.c[SLOT_ROTATION], x, nf, np, PIPE_DEFAULT_ROUNDS) == SUBSFM_OK)
        stages |= SUBSFM_SB_STAGE_ROTATION;
    if (np >= 8) {
        sf_sb_wide_candidate(&w.c[SLOT_WIDE], x, nf, np,
                             w.c[SLOT_ROTATION].status >= 0 ? w.c[SLOT_ROTATION].R : NULL, w.wide);
        stages |= SUBSFM_SB_STAGE_WIDE;
    }

    /* 2. fits */
    fit_models(&w, x, nf, np, iterations);
    if (iterations > 0) stages |= SUBSFM_SB_STAGE_REFINE;
    if (nf >= 4) {
        best[SUBSFM_MOTION_GENERAL] = &w.c[SLOT_BEST_GENERAL];
        best[SUBSFM_MOTION_PLANAR] = &w.c[SLOT_BEST_PLANAR];
    } else {
        /* two translations span a plane: the unconstrained fit is the planar model */
        keep_better(&w.c[SLOT_BEST_GENERAL], &w.c[SLOT_BEST_PLANAR], nf, np);
        best[SUBSFM_MOTION_PLANAR] = &w.c[SLOT_BEST_GENERAL];
    }
    best[SUBSFM_MOTION_LINEAR] = &w.c[SLOT_BEST_LINEAR];
    /* rotation only competes with a translation model that fitted: without
     * one the data give no noise level to judge it by (a wide baseline every
     * start failed on is not a rotation), or when a start found no
     * translation at all (s1 of H D W below 1e-10: SUBSFM_ROTATION_ONLY) */
    if (rotation_seen || w.c[SLOT_BEST_GENERAL].status >= 0 || w.c[SLOT_BEST_PLANAR].status >= 0 ||
        w.c[SLOT_BEST_LINEAR].status >= 0)
        best[SUBSFM_MOTION_ROTATION] = &w.c[SLOT_ROTATION];

    /* 3. selection */
    select_model(&ch, &w, best, x, nf, np, o->noise_sigma);
    /* images on a line in every frame (collinear points): no answer, rotation
     * only included, is right; the unbiased variance of the general model's
     * 2 nf np - 3 np - k degrees of freedom (the floor when nothing fitted) */
    st = sf_sb_collinear_check(x, nf, np, ch.s2, 2.0 * nf * np - 3.0 * np -
                                                 sf_sb_motion_parameters(SUBSFM_MOTION_GENERAL, nf));
    if (st != SUBSFM_OK) return st;
    if (ch.motion == 0) return first_error != SUBSFM_OK ? first_error : SUBSFM_ERR_NO_CONVERGENCE;
    level = data_noise_level(o);
    if (ch.motion == SUBSFM_MOTION_ROTATION && misfits(best[ch.motion], level, nf, np))
        best_fitting_translation(&ch, best);   /* rotation only does not fit either */
    chosen = best[ch.answer];

    /* 4. the answer, 5. the report */
    subsfm_sb_report_init(&rep);
    rep.motion = ch.motion;
    rep.answer_motion = ch.answer;
    rep.inliers = np;   /* a plain solve rests on every track (header) */
    rep.noise_level = sqrt(ch.s2);
    rep.stages = stages;
    rep.runner_up_motion = ch.runner_up;
    rep.criterion_margin = ch.margin;
    rep.cost_after = chosen->cost;
    if (ch.motion == SUBSFM_MOTION_ROTATION) {
        int p;
        memcpy(R, chosen->R, sizeof(double) * 9 * (size_t)nf);
        memset(T, 0, sizeof(double) * 3 * (size_t)nf);
        for (p = 0; p < np; ++p) Z[p] = 1.0;
        rep.cost_before = rep.cost_after;
        rep.converged = 1;
        sf_sb_write_report(report, &rep);
        return SUBSFM_ROTATION_ONLY;
    }
    st = sf_sb_structure_check(chosen->X, np, rep.noise_level, w.e);
    if (st != SUBSFM_OK) return st;
    st = write_answer(R, T, Z, chosen, nf, np);
    if (st != SUBSFM_OK) return st;
    k = ch.answer == SUBSFM_MOTION_GENERAL ? 0 : ch.answer == SUBSFM_MOTION_PLANAR ? 1 : 2;
    report_start(&rep, &w.c[k], &sub_rep[k], chosen);
    if (ch.motion == SUBSFM_MOTION_PLANAR) plane_normal(rep.normal, best[SUBSFM_MOTION_PLANAR], nf);
    {
        int p;
        for (p = 0; p < np; ++p) w.Z[p] = 1.0 / Z[p];
        rep.residual = sf_sb_reprojection_rms(x, np, nf, R, T + 3, w.Z);
    }
    /* the honest report: an answer that does not fit the data to the noise
     * they imply is qualified, never OK */
    rep.data_noise_level = level;
    sf_sb_track_costs(w.e, x, nf, np, chosen->R, chosen->T, chosen->X);
    rep.misfit = rep.data_noise_level > 0.0 &&
                 (!(rep.residual <= SUBSFM_SB_OK_RESIDUAL_FACTOR * rep.data_noise_level) ||
                  too_many_unexplained(unexplained_tracks(w.e, nf, np, level), np));
    sf_sb_write_report(report, &rep);
    return rep.misfit ? SUBSFM_NOT_CONVERGED : SUBSFM_OK;
}
