/* sb_solve.c - the small-baseline driver (Algorithm 1 of paper 000 with a
 * per-method translation/depth step), its options, validation and workspace. */
#include "smallbase/sb_internal.h"
#include "smallbase/planar.h"
#include "smallbase/sb_select.h"
#include "smallbase/sb_tracks.h"
#include <limits.h>
#include <math.h>
#include <stddef.h>
#include <string.h>

/* Detection thresholds (multiples of the noise edge sigma_hat e), chosen
 * from measurements on the Table 1 generator: see bench/bench_smallbase.c
 * and notes/README-smallbase.md. */
#define SB_DEFAULT_GENERAL_THRESHOLD 1.2
#define SB_DEFAULT_PLANAR_THRESHOLD 1.5
/* SUBSFM_ROTATION_ONLY when s1 is below this multiple of noise_sigma e. */
#define SB_ROTATION_ONLY_FACTOR 2.0
#define SB_MAX_COORDINATE 1e4
/* Depth of the Anderson acceleration of the outer iteration. */
#define SB_DEPTH 3

/* Restarts of a planar solve that misfits (solve_motion, measured there). */
#define SB_PLANAR_RESTARTS 6

void subsfm_sb_options_init(subsfm_sb_options *o)
{
    if (o == NULL) return;
    memset(o, 0, sizeof *o);
    o->struct_size = sizeof *o;
    o->motion = SUBSFM_MOTION_AUTO;
    o->method = SUBSFM_SB_METHOD_AUTO;
    o->max_iterations = 100;
    o->tolerance = 1e-9;
    o->correct_approximation = 1;
    o->whiten = 1;
    o->refit_steps = 1;
    o->noise_sigma = 0.0;
    o->general_threshold = SB_DEFAULT_GENERAL_THRESHOLD;
    o->planar_threshold = SB_DEFAULT_PLANAR_THRESHOLD;
    o->use_known_normal = 0;
    o->multiple_b_count = 3;
    o->multiple_b_alpha_deg = 37.0;
    o->seed = 0;
    o->planar_restarts = SB_PLANAR_RESTARTS;
    o->select = 1;
    o->refine_iterations = 20;
    o->robust = 0;
    o->robust_hypotheses = SB_ROBUST_HYPOTHESES;
}

void subsfm_sb_report_init(subsfm_sb_report *r)
{
    if (r == NULL) return;
    memset(r, 0, sizeof *r);
    r->struct_size = sizeof *r;
}

/* ---- Options ------------------------------------------------------------------------ */

static subsfm_status adopt_options(subsfm_sb_options *o, const subsfm_sb_options *caller)
{
    subsfm_sb_options defaults;
    subsfm_sb_options_init(&defaults);
    if (caller == NULL) { *o = defaults; return SUBSFM_OK; }
    return sf_options_adopt(o, &defaults, sizeof defaults, caller, SF_SB_OPTIONS_FIRST_SIZE);
}

static int is_planar_method(int m)
{
    return m >= SUBSFM_SB_METHOD_SINGLE_B && m <= SUBSFM_SB_METHOD_HYBRID;
}

/* The motion type a method implies, or AUTO when it works with any. */
static int motion_of_method(int m)
{
    if (m == SUBSFM_SB_METHOD_GENERAL) return SUBSFM_MOTION_GENERAL;
    if (m == SUBSFM_SB_METHOD_LINEAR) return SUBSFM_MOTION_LINEAR;
    if (is_planar_method(m)) return SUBSFM_MOTION_PLANAR;
    return SUBSFM_MOTION_AUTO;
}

static subsfm_status check_options(const subsfm_sb_options *o)
{
    int implied;
    if (o->motion < SUBSFM_MOTION_AUTO || o->motion > SUBSFM_MOTION_LINEAR) return SUBSFM_ERR_BAD_OPTION;
    if (o->method < SUBSFM_SB_METHOD_AUTO || o->method > SUBSFM_SB_METHOD_HYBRID) return SUBSFM_ERR_BAD_OPTION;
    if (o->max_iterations < 1 || o->max_iterations > 100000) return SUBSFM_ERR_BAD_OPTION;
    if (!(o->tolerance > 0.0) || !isfinite(o->tolerance)) return SUBSFM_ERR_BAD_OPTION;
    if (o->correct_approximation != 0 && o->correct_approximation != 1) return SUBSFM_ERR_BAD_OPTION;
    if (o->whiten != 0 && o->whiten != 1) return SUBSFM_ERR_BAD_OPTION;
    if (o->refit_steps < 0 || o->refit_steps > 100) return SUBSFM_ERR_BAD_OPTION;
    if (!(o->noise_sigma >= 0.0) || !isfinite(o->noise_sigma)) return SUBSFM_ERR_BAD_OPTION;
    if (!(o->general_threshold > 0.0) || !isfinite(o->general_threshold)) return SUBSFM_ERR_BAD_OPTION;
    if (!(o->planar_threshold > 0.0) || !isfinite(o->planar_threshold)) return SUBSFM_ERR_BAD_OPTION;
    if (o->use_known_normal != 0 && o->use_known_normal != 1) return SUBSFM_ERR_BAD_OPTION;
    if (o->use_known_normal &&
        (!sf_all_finite(o->known_normal, 3) || !(sf_norm3(o->known_normal) > 0.0)))
        return SUBSFM_ERR_BAD_OPTION;
    if (o->multiple_b_count < 1 || o->multiple_b_count > 16) return SUBSFM_ERR_BAD_OPTION;
    if (!(o->multiple_b_alpha_deg > 0.0 && o->multiple_b_alpha_deg < 90.0)) return SUBSFM_ERR_BAD_OPTION;
    if (o->planar_restarts < 0 || o->planar_restarts > 32) return SUBSFM_ERR_BAD_OPTION;
    if (o->select != 0 && o->select != 1) return SUBSFM_ERR_BAD_OPTION;
    if (o->refine_iterations < 0 || o->refine_iterations > 1000) return SUBSFM_ERR_BAD_OPTION;
    if (o->robust != 0 && o->robust != 1) return SUBSFM_ERR_BAD_OPTION;
    if (o->robust_hypotheses < 1 || o->robust_hypotheses > SB_ROBUST_HYPOTHESES_MAX) return SUBSFM_ERR_BAD_OPTION;
    implied = motion_of_method(o->method);
    if (implied != SUBSFM_MOTION_AUTO && o->motion != SUBSFM_MOTION_AUTO && o->motion != implied)
        return SUBSFM_ERR_BAD_OPTION;
    return SUBSFM_OK;
}

static int min_frames(int motion)
{
    if (motion == SUBSFM_MOTION_GENERAL) return 4;
    if (motion == SUBSFM_MOTION_PLANAR) return 3;
    return 2;
}

/* The method for a motion type when the caller left it to the library. */
static int method_for_motion(int motion, int method_opt, int np)
{
    if (method_opt != SUBSFM_SB_METHOD_AUTO) return method_opt;
    if (motion == SUBSFM_MOTION_GENERAL) return SUBSFM_SB_METHOD_GENERAL;
    if (motion == SUBSFM_MOTION_LINEAR) return SUBSFM_SB_METHOD_LINEAR;
    /* planar: hybrid (section 3.3) where the planar step accepts np points
     * (it needs one more than SUBSFM_SB_MIN_POINTS); else the linear-motion
     * algorithm on the two leading singular vectors. */
    return np >= SF_PLANAR_MIN_POINTS ? SUBSFM_SB_METHOD_HYBRID : SUBSFM_SB_METHOD_LINEAR_MOTION;
}

/* Whether a solve with these options can run a planar method (its workspace
 * is then reserved): one asked for, or method AUTO where planar motion can be
 * detected or is forced and np lets AUTO pick HYBRID. */
static int planar_possible(int motion_opt, int method_opt, int np)
{
    if (is_planar_method(method_opt)) return 1;
    if (method_opt != SUBSFM_SB_METHOD_AUTO) return 0;
    if (motion_opt == SUBSFM_MOTION_GENERAL || motion_opt == SUBSFM_MOTION_LINEAR) return 0;
    return method_for_motion(SUBSFM_MOTION_PLANAR, SUBSFM_SB_METHOD_AUTO, np) == SUBSFM_SB_METHOD_HYBRID;
}

static subsfm_status check_sizes(int nf, int np, const subsfm_sb_options *o)
{
    int forced = o->motion != SUBSFM_MOTION_AUTO ? o->motion : motion_of_method(o->method);
    if (nf < 2 || np < SUBSFM_SB_MIN_POINTS) return SUBSFM_ERR_BAD_SIZE;
    if (forced != SUBSFM_MOTION_AUTO && nf < min_frames(forced)) return SUBSFM_ERR_BAD_SIZE;
    /* LAPACK and BLAS index with int. No path holds an np x np matrix: the
     * largest are A (2np x (nf - 1)) and the point blocks of the depth step,
     * the refit and the planar systems (np x 20, np x 10 m, 3np x 10, indexed
     * with size_t; LAPACK and BLAS see 3 np rows at most), so 2 np nf must
     * stay below INT_MAX. */
    if (np > 100000000 || nf > 1000000) return SUBSFM_ERR_SIZE_OVERFLOW;
    if (2 * (size_t)np * (size_t)nf > (size_t)INT_MAX) return SUBSFM_ERR_SIZE_OVERFLOW;
    return SUBSFM_OK;
}

/* ---- Workspace layout ------------------------------------------------------------------ */

typedef struct sb_work {
    double *xs, *ys, *qr, *qtau, *q1;
    double *R, *R_prev;        /* [nf][9] */
    double *D, *A, *S, *s, *Vt;
    double *zeta, *zeta_prev, *Tw, *T, *T_prev;
    double *saved_R, *saved_T, *saved_zeta; /* a solution kept while another type is tried */
    double *ray_weight;        /* [nf][np]: 1 / (|x_p^i| |x_p|) of the rotation step */
    double *hist;              /* Anderson history: SB_DEPTH+1 pairs (x, G(x)) of np + 3n */
    double *scratch;
    size_t scratch_doubles;
    double *persist;
    size_t persist_doubles;
    int *order;                /* [np], for the duplicate check */
} sb_work;

static size_t max_size(size_t a, size_t b) { return a > b ? a : b; }

/* method_opt, motion_opt: the options'. The planar part (dense) is sized only
 * when a planar method can run (planar_possible), for the methods it can
 * select: HYBRID (what AUTO uses for planar motion) and method_opt. */
static subsfm_status scratch_need(int np, int nf, int method_opt, int motion_opt, int nb, size_t *scratch,
                                  size_t *persist)
{
    const int planar = planar_possible(motion_opt, method_opt, np);
    const int n = nf - 1, m = 2 * np;
    size_t need = 0, t = 0, pl_s = 0, pl_p = 0;
    int r, ov = 0;
    subsfm_status st = sf_sb_annihilator_lwork(np, &t);
    if (st != SUBSFM_OK) return st;
    need = t;
    st = sf_sb_factor_lwork(np, n, &t);
    if (st != SUBSFM_OK) return st;
    need = max_size(need, sf_size_add(t, sf_size_mul((size_t)m, (size_t)n, &ov), &ov));
    st = sf_sb_depth_scratch(np, 3, &t);
    if (st != SUBSFM_OK) return st;
    need = max_size(need, t);
    st = sf_sb_direction_scratch(np, &t);
    if (st != SUBSFM_OK) return st;
    need = max_size(need, t);
    st = sf_sb_refit_scratch(np, n, SF_SB_REFIT_FREE, 3, &t);
    if (st != SUBSFM_OK) return st;
    need = max_size(need, t);
    for (r = 1; r <= (planar ? 2 : 1); ++r) { /* rank-1 (linear) and rank-2 (planar) bases */
        st = sf_sb_refit_scratch(np, n, SF_SB_REFIT_BASIS, r, &t);
        if (st != SUBSFM_OK) return st;
        need = max_size(need, t);
    }
    need = max_size(need, (size_t)6 * np + 3 * (size_t)n);
    for (r = SUBSFM_SB_METHOD_SINGLE_B; r <= SUBSFM_SB_METHOD_HYBRID; ++r) {
        size_t a = 0, b = 0;
        if (!planar || (r != method_opt && !(r == SUBSFM_SB_METHOD_HYBRID && method_opt == SUBSFM_SB_METHOD_AUTO)))
            continue;
        st = sf_sb_planar_sizes(r, np, nf, nb, &a, &b);
        if (st != SUBSFM_OK) return st;
        pl_s = max_size(pl_s, a);
        pl_p = max_size(pl_p, b);
    }
    if (ov) return SUBSFM_ERR_SIZE_OVERFLOW;
    *scratch = max_size(need, pl_s);
    /* persist: general keeps a candidate (np + 3n); linear its basis t (3),
     * magnitudes m (n), a candidate (np + n + 3n + 2np) and its bound flag (1) */
    *persist = max_size(pl_p, 4 + 5 * (size_t)n + 3 * (size_t)np);
    return SUBSFM_OK;
}

static subsfm_status sb_layout(sf_arena *a, sb_work *w, int np, int nf, int method_opt, int motion_opt, int nb)
{
    const size_t n = (size_t)nf - 1, m = (size_t)2 * np;
    const size_t kmin = m < n ? m : n;
    int *ov = &a->overflow; /* products of counts can exceed a 32-bit size_t */
    subsfm_status st = scratch_need(np, nf, method_opt, motion_opt, nb, &w->scratch_doubles, &w->persist_doubles);
    if (st != SUBSFM_OK) return st;
    w->xs = sf_arena_doubles(a, np);
    w->ys = sf_arena_doubles(a, np);
    w->qr = sf_arena_doubles(a, 3 * m);
    w->qtau = sf_arena_doubles(a, 3);
    w->q1 = sf_arena_doubles(a, 3 * m);
    w->R = sf_arena_doubles(a, 9 * (size_t)nf);
    w->R_prev = sf_arena_doubles(a, 9 * (size_t)nf);
    w->D = sf_arena_doubles(a, sf_size_mul(m, n, ov));
    w->A = sf_arena_doubles(a, sf_size_mul(m, n, ov));
    w->S = sf_arena_doubles(a, sf_size_mul(m, kmin, ov));
    w->s = sf_arena_doubles(a, n > 3 ? n : 3);
    w->Vt = sf_arena_doubles(a, sf_size_mul(kmin, n, ov));
    w->zeta = sf_arena_doubles(a, np);
    w->zeta_prev = sf_arena_doubles(a, np);
    w->Tw = sf_arena_doubles(a, 3 * n);
    w->T = sf_arena_doubles(a, 3 * n);
    w->T_prev = sf_arena_doubles(a, 3 * n);
    w->ray_weight = sf_arena_doubles(a, sf_size_mul((size_t)nf, (size_t)np, ov));
    w->saved_R = sf_arena_doubles(a, 9 * (size_t)nf);
    w->saved_T = sf_arena_doubles(a, 3 * n);
    w->saved_zeta = sf_arena_doubles(a, np);
    w->hist = sf_arena_doubles(a, 2 * (SB_DEPTH + 1) * ((size_t)np + 3 * n));
    w->persist = sf_arena_doubles(a, w->persist_doubles);
    w->scratch = sf_arena_doubles(a, w->scratch_doubles);
    w->order = sf_arena_ints(a, np);
    return SUBSFM_OK;
}

static subsfm_status measure(size_t *bytes, int np, int nf, int method_opt, int motion_opt, int nb)
{
    sf_arena a;
    sb_work w;
    subsfm_status st;
    sf_arena_measure(&a);
    st = sb_layout(&a, &w, np, nf, method_opt, motion_opt, nb);
    if (st != SUBSFM_OK) return st;
    *bytes = sf_arena_total(&a);
    return *bytes == SIZE_MAX ? SUBSFM_ERR_SIZE_OVERFLOW : SUBSFM_OK;
}

/* The layers of subsfm_sb_solve and of its size query, each calling only the
 * layers below it (no recursion; make check-stack checks the call graph):
 *   robust / masked front (sb_tracks.c, sb_robust.c)
 *     -> sf_sb_solve_complete: the default pipeline (sb_pipeline.c) or
 *     -> sf_sb_solve_paper: the paper's forced path of this file. */
static subsfm_status adopt_and_check(subsfm_sb_options *o, const subsfm_sb_options *opts, int nf, int np)
{
    subsfm_status st = adopt_options(o, opts);
    if (st != SUBSFM_OK) return st;
    st = check_options(o);
    if (st != SUBSFM_OK) return st;
    return check_sizes(nf, np, o);
}

subsfm_status sf_sb_paper_workspace_size(size_t *bytes, int nf, int np, const subsfm_sb_options *opts)
{
    subsfm_sb_options o;
    subsfm_status st = adopt_and_check(&o, opts, nf, np);
    if (st != SUBSFM_OK) return st;
    return measure(bytes, np, nf, o.method, o.motion, o.multiple_b_count);
}

subsfm_status sf_sb_complete_workspace_size(size_t *bytes, int nf, int np, const subsfm_sb_options *opts)
{
    subsfm_sb_options o;
    subsfm_status st = adopt_and_check(&o, opts, nf, np);
    if (st != SUBSFM_OK) return st;
    if (sf_sb_pipeline_applies_to(&o, np)) return sf_sb_pipeline_workspace(bytes, nf, np, &o);
    return measure(bytes, np, nf, o.method, o.motion, o.multiple_b_count);
}

subsfm_status subsfm_sb_workspace_size(size_t *bytes, int nf, int np, const subsfm_sb_options *opts)
{
    subsfm_sb_options o;
    subsfm_status st;
    if (bytes == NULL) return SUBSFM_ERR_NULL_POINTER;
    st = adopt_and_check(&o, opts, nf, np);
    if (st != SUBSFM_OK) return st;
    if (o.robust) return subsfm_sb_visible_workspace_size(bytes, nf, np, &o); /* sb_tracks.c */
    return sf_sb_complete_workspace_size(bytes, nf, np, &o);
}

/* ---- Input checks ----------------------------------------------------------------------- */

static int rotation_ok(const double *R)
{
    double RtR[9], I[9];
    int i;
    sf_mat3_mul_at_b(RtR, R, R);
    sf_mat3_identity(I);
    for (i = 0; i < 9; ++i)
        if (fabs(RtR[i] - I[i]) > 1e-6) return 0;
    return sf_mat3_det(R) > 0.0;
}

/* Order of point indices by frame-0 (x, y); ctx is x. */
static int point_less(const void *ctx, int a, int b)
{
    const double *x = (const double *)ctx;
    if (x[2 * a] != x[2 * b]) return x[2 * a] < x[2 * b];
    return x[2 * a + 1] < x[2 * b + 1];
}

static int has_duplicate_points(const double *x, int np, int *order)
{
    int i;
    sf_sort_indices(order, np, point_less, x);
    for (i = 1; i < np; ++i) {
        int a = order[i - 1], b = order[i];
        double scale = 1.0 + fabs(x[2 * a]) + fabs(x[2 * a + 1]);
        if (fabs(x[2 * a] - x[2 * b]) <= 1e-12 * scale) {
            /* sorted by x first: also scan the run of equal x for equal y */
            int j;
            for (j = i; j < np && fabs(x[2 * a] - x[2 * order[j]]) <= 1e-12 * scale; ++j)
                if (fabs(x[2 * a + 1] - x[2 * order[j] + 1]) <= 1e-12 * scale) return 1;
        }
    }
    return 0;
}

static subsfm_status check_input(const double *x, int nf, int np, const double *R_init, int *order)
{
    const size_t count = (size_t)nf * np * 2;
    size_t i;
    int moved = 0, f;
    if (!sf_all_finite(x, count)) return SUBSFM_ERR_NONFINITE;
    if (R_init != NULL) {
        if (!sf_all_finite(R_init, 9 * (size_t)nf)) return SUBSFM_ERR_NONFINITE;
        for (f = 1; f < nf; ++f)
            if (!rotation_ok(R_init + 9 * f)) return SUBSFM_ERR_BAD_OPTION;
    }
    for (i = 0; i < count; ++i)
        if (fabs(x[i]) > SB_MAX_COORDINATE) return SUBSFM_ERR_POINT_AT_INFINITY;
    if (has_duplicate_points(x, np, order)) return SUBSFM_ERR_DUPLICATE_POINTS;
    for (i = (size_t)np * 2; i < count && !moved; ++i)
        if (x[i] != x[i % ((size_t)np * 2)]) moved = 1;
    return moved ? SUBSFM_OK : SUBSFM_ERR_NO_MOTION;
}

/* ---- Method steps ---------------------------------------------------------------------- */

static double state_cost(sf_sb_state *st, const double *zeta, const double *Tw)
{
    return sf_sb_cost(zeta, Tw, st->A, st->q1, st->xs, st->ys, st->np, st->n, st->scratch);
}

/* Algorithm 1 steps 3a-3b with the refit: zeta from span(S), Tw by least
 * squares (the paper's T = U^-1 M^T is the same on noise-free data; least
 * squares is the best Tw for that zeta), then, from the better of this and
 * the previous iterate, refit_steps safeguarded Gauss-Newton steps. */
static subsfm_status step_general(sf_sb_state *st)
{
    const int np = st->np, n = st->n;
    double *zeta_new = st->persist, *Tw_new = st->persist + np;
    double cost_new, cost_old = 0.0, cost;
    subsfm_status s;
    if (sf_sb_refit_only(st)) {
        /* converging: the previous iterate is the better start (the step-3a
         * candidate, not least-squares optimal, loses the comparison) */
        s = sf_sb_refit(st->zeta, NULL, st->Tw, st->Tw, &cost, SF_SB_REFIT_FREE, 3, st->opts->refit_steps,
                        st->A, st->q1, st->xs, st->ys, np, n, st->scratch, st->scratch_doubles);
        if (s != SUBSFM_OK) return s;
        return sf_sb_normalise_scale(st->zeta, st->Tw, np, n);
    }
    s = sf_sb_inverse_depths_general_from(zeta_new, st->have_estimate ? st->zeta : NULL, st->S, st->q1,
                                          st->xs, st->ys, np, st->scratch, st->scratch_doubles);
    if (s == SUBSFM_OK) s = sf_sb_fit_translations(Tw_new, zeta_new, st->A, st->q1, st->xs, st->ys, np, n, st->scratch);
    if (s != SUBSFM_OK && !st->have_estimate) return s;
    cost_new = s == SUBSFM_OK ? state_cost(st, zeta_new, Tw_new) : HUGE_VAL;
    if (st->have_estimate) {
        if (sf_sb_fit_translations(st->Tw, st->zeta, st->A, st->q1, st->xs, st->ys, np, n, st->scratch) == SUBSFM_OK)
            cost_old = state_cost(st, st->zeta, st->Tw);
        else
            cost_old = HUGE_VAL;
    }
    if (!st->have_estimate || cost_new < cost_old) {
        memcpy(st->zeta, zeta_new, sizeof(double) * np);
        memcpy(st->Tw, Tw_new, sizeof(double) * 3 * (size_t)n);
    }
    s = sf_sb_refit(st->zeta, NULL, st->Tw, st->Tw, &cost, SF_SB_REFIT_FREE, 3, st->opts->refit_steps,
                    st->A, st->q1, st->xs, st->ys, np, n, st->scratch, st->scratch_doubles);
    if (s != SUBSFM_OK) return s;
    return sf_sb_normalise_scale(st->zeta, st->Tw, np, n);
}

/* The linear step bounds the inverse depths (below) once the iterates change
 * by less than this: before, the rotations still carry errors of order tau
 * and the first estimates put points on the wrong side of zero that the next
 * iterations bring back (measured: bounding from the first iteration pinned
 * half the points of some 1.5 px scenes at the floor and ended 150 degrees
 * off). */
#define SB_BOUND_CHANGE 1e-2

/* zeta := max(zeta, floor), floor = SF_SB_FAR_RATIO mean(zeta): the bound of
 * the linear-motion estimates (a point near the focus of expansion has too
 * little parallax for the sign of its inverse depth to survive the noise).
 * SUBSFM_ERR_DEGENERATE when mean(zeta) is not positive. */
static subsfm_status floor_inverse_depths(double *zeta, int np)
{
    double floor = 0.0;
    int p;
    for (p = 0; p < np; ++p) floor += zeta[p];
    floor *= SF_SB_FAR_RATIO / np;
    if (!(floor > 0.0) || !isfinite(floor)) return SUBSFM_ERR_DEGENERATE;
    for (p = 0; p < np; ++p)
        if (!(zeta[p] >= floor)) zeta[p] = floor;
    return SUBSFM_OK;
}

/* The rank-1 translations nearest to Tw (3 x n): t (unit, in/out: the
 * start of the power iteration on Tw Tw^T, e.g. the previous direction) and
 * m = Tw^T t. Comparing the method's estimate with t m^T of the previous
 * step instead of the iterate the driver kept made period-3 cycles (the
 * kept iterate lost to the estimate every third iteration). */
static void rank_one_translations(double t[3], double *m, const double *Tw, int n)
{
    double G[9] = { 0 }, v[3], nv;
    int k, a, b, it;
    for (k = 0; k < n; ++k)
        for (a = 0; a < 3; ++a)
            for (b = 0; b < 3; ++b) G[a + 3 * b] += Tw[3 * k + a] * Tw[3 * k + b];
    if (!(sf_norm3(t) > 0.0)) t[0] = t[1] = t[2] = 1.0;
    for (it = 0; it < 50; ++it) {
        double d = 0.0;
        sf_mat3_apply(v, G, t);
        nv = sf_norm3(v);
        if (!(nv > 0.0) || !isfinite(nv)) break;
        for (a = 0; a < 3; ++a) {
            v[a] /= nv;
            d += (v[a] - t[a]) * (v[a] - t[a]);
            t[a] = v[a];
        }
        if (d < 1e-30) break;
    }
    nv = sf_norm3(t);
    for (a = 0; a < 3; ++a) t[a] /= nv;
    for (k = 0; k < n; ++k) m[k] = Tw[3 * k] * t[0] + Tw[3 * k + 1] * t[1] + Tw[3 * k + 2] * t[2];
}

/* Direction of the leading singular vector as a flow field, depths for it
 * (held above the far floor), magnitudes m by least squares; then the rank-1
 * refit over inverse depths above the floor (sf_sb_refit_floor). The basis t
 * and magnitudes m persist so that the next iteration can start from them. */
static subsfm_status step_linear(sf_sb_state *st)
{
    const int np = st->np, n = st->n;
    const size_t m2 = (size_t)2 * np;
    double *tp = st->persist, *mp = st->persist + 3;
    double t[3], c, *zeta_new, *m_new, *Tw_new, *f, cost, cost_old = HUGE_VAL, cost_new;
    int k, p, bounded;
    subsfm_status s;
    zeta_new = mp + n;
    m_new = zeta_new + np;
    Tw_new = m_new + n;
    f = Tw_new + 3 * (size_t)n;
    /* the bound, once on, stays on for the solve (switching it back and forth
     * made 3-cycles): its flag is the last persistent double */
    if (st->have_estimate && st->last_change < SB_BOUND_CHANGE) f[2 * (size_t)np] = 1.0;
    bounded = f[2 * (size_t)np] != 0.0;
    s = sf_sb_flow_translation_direction(t, st->S, st->xs, st->ys, np, st->scratch,
                                         st->scratch_doubles);
    if (s == SUBSFM_OK)
        s = sf_sb_inverse_depths_given_directions(zeta_new, &c, t, 1, st->S, st->q1, st->xs, st->ys, np,
                                                  st->scratch,
                                                  st->scratch_doubles);
    if (s == SUBSFM_OK && bounded) s = floor_inverse_depths(zeta_new, np);
    if (s == SUBSFM_OK) {
        double ff = 0.0;
        for (p = 0; p < np; ++p) {
            f[p] = zeta_new[p] * (t[2] * st->xs[p] - t[0]);
            f[np + p] = zeta_new[p] * (t[2] * st->ys[p] - t[1]);
        }
        sf_sb_project_rotation_out(f, 1, st->q1, np);
        for (p = 0; p < (int)m2; ++p) ff += f[p] * f[p];
        if (!(ff > 0.0)) s = SUBSFM_ERR_DEGENERATE;
        for (k = 0; k < n && s == SUBSFM_OK; ++k) {
            double acc = 0.0;
            for (p = 0; p < (int)m2; ++p) acc += f[p] * st->A[(size_t)k * m2 + p];
            m_new[k] = acc / ff;
            for (p = 0; p < 3; ++p) Tw_new[3 * k + p] = t[p] * m_new[k];
        }
    }
    if (s != SUBSFM_OK && !st->have_estimate) return s;
    cost_new = s == SUBSFM_OK ? state_cost(st, zeta_new, Tw_new) : HUGE_VAL;
    if (st->have_estimate) {
        /* the previous iterate as the driver holds it (Anderson mixing and the
         * halving safeguard act on Tw, not on the persistent t, m) */
        rank_one_translations(tp, mp, st->Tw, n);
        for (k = 0; k < n; ++k)
            for (p = 0; p < 3; ++p) st->Tw[3 * k + p] = tp[p] * mp[k];
        cost_old = state_cost(st, st->zeta, st->Tw);
    }
    if (!st->have_estimate || cost_new < cost_old) {
        memcpy(st->zeta, zeta_new, sizeof(double) * np);
        memcpy(tp, t, sizeof t);
        memcpy(mp, m_new, sizeof(double) * n);
    }
    if (bounded)
        s = sf_sb_refit_floor(st->zeta, tp, mp, st->Tw, &cost, 1, st->opts->refit_steps, SF_SB_FAR_RATIO,
                              st->A, st->q1, st->xs, st->ys, np, n, st->scratch, st->scratch_doubles);
    else
        s = sf_sb_refit(st->zeta, tp, mp, st->Tw, &cost, SF_SB_REFIT_BASIS, 1, st->opts->refit_steps, st->A,
                        st->q1, st->xs, st->ys, np, n, st->scratch, st->scratch_doubles);
    if (s != SUBSFM_OK) return s;
    {
        /* keep |t| = 1 in the persistent basis */
        double nt = sf_norm3(tp);
        if (!(nt > 0.0)) return SUBSFM_ERR_DEGENERATE;
        for (p = 0; p < 3; ++p) tp[p] /= nt;
        for (k = 0; k < n; ++k) mp[k] *= nt;
    }
    {
        /* the cost is the same for (-zeta, -Tw): the unbounded refit can end
         * with mean(zeta) < 0 (measured: 9 of 1000 scenes at tau 0.1-0.2, 2 px,
         * in the first iteration, then SUBSFM_ERR_DEGENERATE); the sign is the
         * one of a positive mean, as for the linear estimate */
        double sum = 0.0;
        for (p = 0; p < np; ++p) sum += st->zeta[p];
        if (sum < 0.0) {
            for (p = 0; p < np; ++p) st->zeta[p] = -st->zeta[p];
            for (k = 0; k < 3 * n; ++k) st->Tw[k] = -st->Tw[k];
        }
    }
    s = sf_sb_normalise_scale(st->zeta, st->Tw, np, n);
    if (s == SUBSFM_OK) /* m follows the normalised Tw = t m^T */
        for (k = 0; k < n; ++k) mp[k] = st->Tw[3 * k] * tp[0] + st->Tw[3 * k + 1] * tp[1] + st->Tw[3 * k + 2] * tp[2];
    return s;
}

/* The paper's linear motion algorithm ([7]; section 4 item 1), on the leading
 * `rank` singular vectors: a translation direction per singular vector (the
 * linear estimate of [3], then refined "by minimizing appropriate error
 * functions": sf_sb_refine_flow_direction), the depths from all of them at
 * once, the magnitudes by least squares. */
static subsfm_status step_linear_motion(sf_sb_state *st)
{
    const int np = st->np, n = st->n, k = st->rank < st->kmin ? st->rank : st->kmin;
    double t[9], c[3];
    int j, col, a;
    subsfm_status s;
    for (j = 0; j < k; ++j) {
        s = sf_sb_flow_translation_direction(t + 3 * j, st->S + (size_t)j * 2 * np, st->xs, st->ys, np,
                                             st->scratch, st->scratch_doubles);
        if (s == SUBSFM_OK)
            s = sf_sb_refine_flow_direction(t + 3 * j, st->S + (size_t)j * 2 * np, st->q1, st->xs, st->ys, np,
                                            st->scratch, st->scratch_doubles);
        if (s != SUBSFM_OK) return s;
    }
    s = sf_sb_inverse_depths_given_directions(st->zeta, c, t, k, st->S, st->q1, st->xs, st->ys, np,
                                              st->scratch, st->scratch_doubles);
    if (s != SUBSFM_OK) return s;
    /* the far-point bound of the linear step (step_linear), on from the first
     * iteration that changes by less than SB_BOUND_CHANGE to the end (flag:
     * persist[0]) */
    if (st->have_estimate && st->last_change < SB_BOUND_CHANGE) st->persist[0] = 1.0;
    if (st->persist[0] != 0.0) {
        s = floor_inverse_depths(st->zeta, np);
        if (s != SUBSFM_OK) return s;
    }
    /* The magnitudes: Tw = [t_1 .. t_k] M with M (k x n) minimising
     * ||A - P Phi(zeta) Tw|| = ||A - F M||, F = [P B(t_j) zeta]_j (2np x k).
     * From the factors instead (A ~ sum_j s_j u_j v_j^T with P B(t_j) zeta =
     * c_j u_j: M_j = (s_j / c_j) v_j^T) a direction whose singular vector is
     * mostly noise has c_j near 0 and a magnitude that explodes (measured:
     * most of the 41 failures per 1000 at tau 0.1-0.2, 2 px, planar, Table 2's
     * scenes); the least squares is the same on noise-free data. */
    {
        const size_t m2 = (size_t)2 * np;
        double *F = st->scratch, G[9], *Mk = st->scratch + m2 * k;
        (void)c;
        for (j = 0; j < k; ++j) {
            const double *tj = t + 3 * j;
            double *f = F + m2 * j;
            for (a = 0; a < np; ++a) {
                f[a] = st->zeta[a] * (tj[2] * st->xs[a] - tj[0]);
                f[np + a] = st->zeta[a] * (tj[2] * st->ys[a] - tj[1]);
            }
            sf_sb_project_rotation_out(f, 1, st->q1, np);
        }
        for (j = 0; j < k; ++j) {
            for (a = 0; a < k; ++a) G[j + k * a] = sf_dot(F + m2 * j, F + m2 * a, m2);
            for (col = 0; col < n; ++col) Mk[j + (size_t)k * col] = sf_dot(F + m2 * j, st->A + m2 * col, m2);
        }
        s = sf_cholesky(k, G, k);
        if (s == SUBSFM_OK) s = sf_cholesky_solve(k, n, G, k, Mk, k);
        if (s != SUBSFM_OK) return s == SUBSFM_ERR_RANK_DEFICIENT ? SUBSFM_ERR_DEGENERATE : s;
        memset(st->Tw, 0, sizeof(double) * 3 * (size_t)n);
        for (j = 0; j < k; ++j)
            for (col = 0; col < n; ++col)
                for (a = 0; a < 3; ++a) st->Tw[3 * col + a] += t[3 * j + a] * Mk[j + (size_t)k * col];
    }
    return sf_sb_normalise_scale(st->zeta, st->Tw, np, n);
}

static subsfm_status method_step(int method, sf_sb_state *st)
{
    switch (method) {
    case SUBSFM_SB_METHOD_GENERAL: return step_general(st);
    case SUBSFM_SB_METHOD_LINEAR: return step_linear(st);
    case SUBSFM_SB_METHOD_LINEAR_MOTION: return step_linear_motion(st);
    default: return sf_sb_step_planar(method, st);
    }
}

/* ---- Motion type ------------------------------------------------------------------------ */

static int rank_of_motion(int motion)
{
    return motion == SUBSFM_MOTION_GENERAL ? 3 : motion == SUBSFM_MOTION_PLANAR ? 2 : 1;
}

/* sigma_hat: noise_sigma, or the RMS entry of the part of H D W beyond rank
 * 3 (s4..s_kmin), or 0 when neither is available. */
static double noise_level(const double *s, int kmin, int np, int n, double noise_sigma)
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
    double sigma = noise_level(s_all, kmin, np, n, o->noise_sigma);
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
    while (n + 1 < min_frames(motion)) motion = motion == SUBSFM_MOTION_GENERAL ? SUBSFM_MOTION_PLANAR : SUBSFM_MOTION_LINEAR;
    return motion;
}


/* ---- The iteration ---------------------------------------------------------------------- */

typedef struct sb_problem {
    const double *x;
    int nf, np, n, kmin;
    const double *R_init;
    subsfm_sb_options o;
    sb_work w;
} sb_problem;

static subsfm_status rotations(sb_problem *pb, int use_estimate)
{
    sb_work *w = &pb->w;
    int i;
    sf_mat3_identity(w->R);
    for (i = 1; i < pb->nf; ++i) {
        /* with an estimate, w->R holds the previous rotations: start from them */
        subsfm_status st = sf_sb_rotation_step_weighted(w->R + 9 * i, pb->x, pb->np, i,
                                                        use_estimate ? w->T + 3 * (i - 1) : NULL,
                                                        w->zeta, w->ray_weight + (size_t)i * pb->np,
                                                        use_estimate ? w->R + 9 * i : NULL);
        if (st != SUBSFM_OK) return st;
    }
    return SUBSFM_OK;
}

/* Steps 2-3: D (corrected), A = P D W and its SVD (skipped when svd = 0). */
static subsfm_status factor_current_svd(sb_problem *pb, int have_estimate, int svd)
{
    sb_work *w = &pb->w;
    const int np = pb->np, n = pb->n;
    size_t lwork = w->scratch_doubles - (size_t)2 * np * n;
    subsfm_status st = sf_sb_displacement_matrix(w->D, pb->x, np, pb->nf, w->R);
    if (st != SUBSFM_OK) return st;
    if (have_estimate && pb->o.correct_approximation) sf_sb_correct_displacements(w->D, np, n, w->T, w->zeta);
    memcpy(w->A, w->D, sizeof(double) * (size_t)2 * np * n);
    if (pb->o.whiten) sf_sb_whiten_columns(w->A, 2 * np, n, 2 * np, 0);
    sf_sb_project_rotation_out(w->A, n, w->q1, np);
    if (!svd) return SUBSFM_OK;
    return sf_sb_factor_displacements(w->S, w->s, w->Vt, w->A, np, n, w->scratch,
                                      w->scratch + (size_t)2 * np * n, lwork);
}

static subsfm_status factor_current(sb_problem *pb, int have_estimate)
{
    return factor_current_svd(pb, have_estimate, 1);
}

static void fill_state(sf_sb_state *st, sb_problem *pb, int rank, int have_estimate, int iteration,
                       double last_change)
{
    sb_work *w = &pb->w;
    st->last_change = last_change;
    st->np = pb->np;
    st->nf = pb->nf;
    st->n = pb->n;
    st->x = pb->x;
    st->xs = w->xs;
    st->ys = w->ys;
    st->qr = w->qr;
    st->qtau = w->qtau;
    st->q1 = w->q1;
    st->A = w->A;
    st->S = w->S;
    st->s = w->s;
    st->Vt = w->Vt;
    st->kmin = pb->kmin;
    st->rank = rank;
    st->have_estimate = have_estimate;
    st->iteration = iteration;
    st->zeta = w->zeta;
    st->Tw = w->Tw;
    st->opts = &pb->o;
    st->scratch = w->scratch;
    st->scratch_doubles = w->scratch_doubles;
    st->persist = w->persist;
    st->persist_doubles = w->persist_doubles;
}

typedef struct sb_outcome {
    int iterations, converged;
    double normal[3];
} sb_outcome;

/* After the method step: T from Tw, and the rotations of step 1 of the next
 * iteration from the new (T, zeta); returns the reprojection residual. */
static subsfm_status complete_iterate(sb_problem *pb, double *residual)
{
    sb_work *w = &pb->w;
    subsfm_status s;
    memcpy(w->T, w->Tw, sizeof(double) * 3 * (size_t)pb->n);
    if (pb->o.whiten) sf_sb_whiten_columns(w->T, 3, pb->n, 3, 1);
    s = rotations(pb, 1);
    if (s != SUBSFM_OK) return s;
    *residual = sf_sb_reprojection_rms(pb->x, pb->np, pb->nf, w->R, w->T, w->zeta);
    return SUBSFM_OK;
}

/* Anderson acceleration (depth SB_DEPTH) of the fixed-point map x -> G(x) of
 * the outer iteration, x = (zeta, T): with f_j = G(x_j) - x_j, the next
 * iterate is G(x_k) - sum_j gamma_j (G_j+1 - G_j), gamma minimising
 * |f_k - sum_j gamma_j (f_j+1 - f_j)|. hist holds `count` pairs (x_j, G_j),
 * newest last; the result goes to out. Returns 0 when it declines (too little
 * history, a singular fit, or a non-positive inverse depth). */
static int anderson_step(double *out, const double *hist, int count, int dim, int np)
{
    const int m = count - 1 < SB_DEPTH ? count - 1 : SB_DEPTH;
    double Mt[SB_DEPTH * SB_DEPTH], rhs[SB_DEPTH], gamma[SB_DEPTH];
    const double *xk = hist + (size_t)(count - 1) * 2 * dim, *gk = xk + dim;
    int a, b, i;
    if (m < 1) return 0;
    for (a = 0; a < m; ++a) {
        /* column a: difference of pairs count-2-a -> count-1-a */
        const double *x1 = hist + (size_t)(count - 1 - a) * 2 * dim, *g1 = x1 + dim;
        const double *x0 = hist + (size_t)(count - 2 - a) * 2 * dim, *g0 = x0 + dim;
        double r = 0.0;
        for (b = 0; b <= a; ++b) {
            const double *y1 = hist + (size_t)(count - 1 - b) * 2 * dim, *h1 = y1 + dim;
            const double *y0 = hist + (size_t)(count - 2 - b) * 2 * dim, *h0 = y0 + dim;
            double s = 0.0;
            for (i = 0; i < dim; ++i)
                s += ((g1[i] - x1[i]) - (g0[i] - x0[i])) * ((h1[i] - y1[i]) - (h0[i] - y0[i]));
            Mt[a + SB_DEPTH * b] = Mt[b + SB_DEPTH * a] = s;
        }
        for (i = 0; i < dim; ++i) r += ((g1[i] - x1[i]) - (g0[i] - x0[i])) * (gk[i] - xk[i]);
        rhs[a] = r;
    }
    {
        /* gamma = Mt^-1 rhs by Gaussian elimination with partial pivoting (m <= SB_DEPTH) */
        double Mw[SB_DEPTH * SB_DEPTH], scale = 0.0;
        int piv;
        for (a = 0; a < m; ++a) {
            for (b = 0; b < m; ++b) Mw[a + SB_DEPTH * b] = Mt[a + SB_DEPTH * b];
            gamma[a] = rhs[a];
            if (Mt[a + SB_DEPTH * a] > scale) scale = Mt[a + SB_DEPTH * a];
        }
        if (!(scale > 0.0)) return 0;
        for (a = 0; a < m; ++a) {
            double best = 0.0;
            piv = a;
            for (b = a; b < m; ++b)
                if (fabs(Mw[b + SB_DEPTH * a]) > best) { best = fabs(Mw[b + SB_DEPTH * a]); piv = b; }
            if (!(best > 1e-12 * scale)) return 0;
            if (piv != a) {
                for (b = 0; b < m; ++b) {
                    double t = Mw[a + SB_DEPTH * b]; Mw[a + SB_DEPTH * b] = Mw[piv + SB_DEPTH * b]; Mw[piv + SB_DEPTH * b] = t;
                }
                { double t = gamma[a]; gamma[a] = gamma[piv]; gamma[piv] = t; }
            }
            for (b = a + 1; b < m; ++b) {
                double f = Mw[b + SB_DEPTH * a] / Mw[a + SB_DEPTH * a];
                for (i = a; i < m; ++i) Mw[b + SB_DEPTH * i] -= f * Mw[a + SB_DEPTH * i];
                gamma[b] -= f * gamma[a];
            }
        }
        for (a = m - 1; a >= 0; --a) {
            for (b = a + 1; b < m; ++b) gamma[a] -= Mw[a + SB_DEPTH * b] * gamma[b];
            gamma[a] /= Mw[a + SB_DEPTH * a];
        }
    }
    for (i = 0; i < dim; ++i) {
        double v = gk[i];
        for (a = 0; a < m; ++a) {
            const double *g1 = hist + (size_t)(count - 1 - a) * 2 * dim + dim;
            const double *g0 = hist + (size_t)(count - 2 - a) * 2 * dim + dim;
            v -= gamma[a] * (g1[i] - g0[i]);
        }
        out[i] = v;
    }
    for (i = 0; i < np; ++i)
        if (!(out[i] > 0.0) || !isfinite(out[i])) return 0;
    for (i = np; i < dim; ++i)
        if (!isfinite(out[i])) return 0;
    return 1;
}

/* Algorithm 1 with the given method from the start (T = 0 or R_init).
 * Safeguards (not in the paper): the plain iteration can fall into a 2-cycle
 * or diverge at large tau (about 1% of scenes above tau 0.45). An iterate
 * whose reprojection residual exceeds twice the previous one is pulled back
 * halfway towards the previous iterate (up to 6 times) before it is kept.
 * Acceleration: from the third iteration on, Anderson mixing of the last
 * iterates (kept only when it does not raise the residual above twice the
 * previous one; else the plain iterate is used and the history restarts). */
static subsfm_status iterate(sb_problem *pb, int motion, int method, sb_outcome *out, int start_ready)
{
    sb_work *w = &pb->w;
    const int np = pb->np, n = pb->n, nf = pb->nf, dim = np + 3 * n;
    sf_sb_state st;
    subsfm_status s;
    double res_prev = HUGE_VAL, last_change = HUGE_VAL;
    int it, have = 0, i, count = 0;
    memset(w->persist, 0, sizeof(double) * w->persist_doubles);
    memset(st.normal, 0, sizeof st.normal);
    memset(out, 0, sizeof *out);
    if (!start_ready) {
        if (pb->R_init != NULL) {
            memcpy(w->R, pb->R_init, sizeof(double) * 9 * (size_t)nf);
            sf_mat3_identity(w->R);
        } else {
            s = rotations(pb, 0);
            if (s != SUBSFM_OK) return s;
        }
    }
    for (it = 1; it <= pb->o.max_iterations; ++it) {
        double change, res;
        int half;
        fill_state(&st, pb, rank_of_motion(motion), have, it, last_change);
        /* a converging general or planar step refits the previous iterate from A
         * alone (sf_sb_refit_only): the factorization is not needed */
        if (!(it == 1 && start_ready)) { /* start_ready: the caller factored the start */
            int refit_only = (method == SUBSFM_SB_METHOD_GENERAL || is_planar_method(method)) &&
                             sf_sb_refit_only(&st);
            s = factor_current_svd(pb, have, !refit_only);
            if (s != SUBSFM_OK) return s;
        }
        s = method_step(method, &st);
        if (s != SUBSFM_OK) return s;
        memcpy(w->T, w->Tw, sizeof(double) * 3 * (size_t)n);
        if (pb->o.whiten) sf_sb_whiten_columns(w->T, 3, n, 3, 1);
        if (have) {
            /* history pair (x_k, G(x_k)) */
            double *slot;
            if (count == SB_DEPTH + 1) {
                memmove(w->hist, w->hist + 2 * (size_t)dim, sizeof(double) * 2 * (size_t)dim * SB_DEPTH);
                --count;
            }
            slot = w->hist + (size_t)count * 2 * dim;
            memcpy(slot, w->zeta_prev, sizeof(double) * np);
            memcpy(slot + np, w->T_prev, sizeof(double) * 3 * (size_t)n);
            memcpy(slot + dim, w->zeta, sizeof(double) * np);
            memcpy(slot + dim + np, w->T, sizeof(double) * 3 * (size_t)n);
            ++count;
            if (anderson_step(w->D, w->hist, count, dim, np)) {
                /* D is free until the next factor_current: use it as scratch */
                double mean = 0.0;
                for (i = 0; i < np; ++i) mean += w->D[i];
                mean /= np;
                for (i = 0; i < np; ++i) w->zeta[i] = w->D[i] / mean;
                for (i = 0; i < 3 * n; ++i) w->T[i] = w->D[np + i] * mean;
            }
        }
        memcpy(w->Tw, w->T, sizeof(double) * 3 * (size_t)n);
        if (pb->o.whiten) sf_sb_whiten_columns(w->Tw, 3, n, 3, 0);
        s = rotations(pb, 1);
        if (s != SUBSFM_OK) return s;
        /* the residual guards against jumps; once the iterates settle it is skipped */
        res = last_change < 1e-2 ? res_prev : sf_sb_reprojection_rms(pb->x, np, nf, w->R, w->T, w->zeta);
        if (have && !(res <= 2.0 * res_prev) && count > 0) {
            /* the accelerated iterate is worse: back to the plain one */
            const double *g = w->hist + (size_t)(count - 1) * 2 * dim + dim;
            memcpy(w->zeta, g, sizeof(double) * np);
            memcpy(w->T, g + np, sizeof(double) * 3 * (size_t)n);
            count = 0;
            s = complete_iterate(pb, &res);
            if (s != SUBSFM_OK) return s;
        }
        for (half = 0; have && !(res <= 2.0 * res_prev) && half < 6; ++half) {
            for (i = 0; i < np; ++i) w->zeta[i] = 0.5 * (w->zeta[i] + w->zeta_prev[i]);
            for (i = 0; i < 3 * n; ++i) w->T[i] = 0.5 * (w->T[i] + w->T_prev[i]);
            memcpy(w->Tw, w->T, sizeof(double) * 3 * (size_t)n);
            if (pb->o.whiten) sf_sb_whiten_columns(w->Tw, 3, n, 3, 0);
            s = complete_iterate(pb, &res);
            if (s != SUBSFM_OK) return s;
        }
        out->iterations = it;
        change = have ? sf_sb_change(w->R, w->R_prev, w->T, w->T_prev, w->zeta, w->zeta_prev, np, nf) : HUGE_VAL;
        memcpy(w->R_prev, w->R, sizeof(double) * 9 * (size_t)nf);
        memcpy(w->T_prev, w->T, sizeof(double) * 3 * (size_t)n);
        memcpy(w->zeta_prev, w->zeta, sizeof(double) * np);
        res_prev = res;
        have = 1;
        last_change = change;
        if (change < pb->o.tolerance) { out->converged = 1; break; }
    }
    memcpy(out->normal, st.normal, sizeof st.normal);
    return SUBSFM_OK;
}

/* The detected model must also fit: a solution whose reprojection residual
 * exceeds SB_MISFIT times the noise level (a correct fit gives about 1.4-1.7
 * times; measured) is the wrong motion type, typically when the T = 0
 * rotations of the first guess showed directions that are not there (seen in
 * about 1% of noise-free linear scenes). Then every other type the frame count
 * allows is solved and the one with the smallest residual is kept, a
 * converged one preferred (better_solution). */
#define SB_MISFIT 4.0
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

/* Whether a candidate (residual r, converged c) beats the best so far: the
 * smaller residual, except that a converged solution beats one that hit the
 * iteration limit unless its residual is more than SB_CONVERGED_MARGIN times
 * larger (an over-parameterised model - general motion on near-planar
 * tracks - can wander along a flat valley without converging, a hair below
 * the residual of the right model: corridor window 6 of tests/python). */
#define SB_CONVERGED_MARGIN 1.1
static int better_solution(double r, int c, double best, int best_c)
{
    if (c && !best_c) return r <= SB_CONVERGED_MARGIN * best;
    if (!c && best_c) return SB_CONVERGED_MARGIN * r < best;
    return r < best;
}

/* A planar solve can settle in a wrong basin on real data (measured: on the
 * corridor's 5-frame windows 2, 3, 5 and 6 the hybrid solve ended at 3-4.4 px
 * instead of 0.5 px for 3 to 5 of 8 seeds, the seed setting the phase of the
 * cone of b's). When a converged planar solution re-projects worse than
 * SB_MISFIT times the noise level (known from s4 and beyond: nf >= 5, or the
 * caller's noise_sigma), it is solved again from SB_PLANAR_RESTARTS other
 * phases and the smallest residual is kept (6 restarts: 55 of those 56
 * window-seed pairs reach 0.5 px; 3 restarts: 53: the default of
 * opts->planar_restarts, SB_PLANAR_RESTARTS). A restart may take half of
 * max_iterations (a good basin converged in 21-40 of 100 on those windows),
 * all of them together twice max_iterations, so a misfitting window costs at
 * most about three single solves (without that budget an intersection solve
 * of a corridor window that never fits ran 7 x 100 iterations: 44 s). *factored:
 * whether the factorization at the returned solution is current. */
#define SB_RESTART_MIN_ITERATIONS 5
static subsfm_status solve_motion(sb_problem *pb, int motion, int method, sb_outcome *out, int start_ready,
                                  int *factored)
{
    sb_work *w = &pb->w;
    const int np = pb->np, nf = pb->nf, n = pb->n;
    const uint64_t seed = pb->o.seed;
    const int max_iterations = pb->o.max_iterations;
    int budget = 2 * max_iterations; /* of all restarts; each at most max_iterations / 2 */
    double sigma, best;
    sb_outcome trial;
    int k;
    subsfm_status st = iterate(pb, motion, method, out, start_ready);
    *factored = 0;
    if (st != SUBSFM_OK || motion != SUBSFM_MOTION_PLANAR) return st;
    if ((st = factor_current(pb, 1)) != SUBSFM_OK) return st;
    *factored = 1;
    sigma = noise_level(w->s, pb->kmin, np, n, pb->o.noise_sigma);
    best = sf_sb_reprojection_rms(pb->x, np, nf, w->R, w->T, w->zeta);
    if (!(sigma > 0.0) || best <= SB_MISFIT * sigma) return SUBSFM_OK;
    save_solution(w, nf, n, np, 1);
    *factored = 0;
    for (k = 1; k <= pb->o.planar_restarts && best > SB_MISFIT * sigma && budget >= SB_RESTART_MIN_ITERATIONS; ++k) {
        double res;
        pb->o.seed = seed + (uint64_t)k * UINT64_C(0x9E3779B97F4A7C15); /* another phase */
        pb->o.max_iterations = budget < max_iterations / 2 ? budget : max_iterations / 2;
        if (pb->o.max_iterations < SB_RESTART_MIN_ITERATIONS) break;
        st = iterate(pb, motion, method, &trial, 0);
        budget -= st == SUBSFM_OK ? trial.iterations : pb->o.max_iterations;
        if (st != SUBSFM_OK || !sf_all_positive_finite(w->zeta, np)) continue;
        res = sf_sb_reprojection_rms(pb->x, np, nf, w->R, w->T, w->zeta);
        if (better_solution(res, trial.converged, best, out->converged)) {
            best = res;
            *out = trial;
            save_solution(w, nf, n, np, 1);
        }
    }
    pb->o.seed = seed;
    pb->o.max_iterations = max_iterations;
    save_solution(w, nf, n, np, 0);
    return SUBSFM_OK;
}

static subsfm_status fit_check(sb_problem *pb, int *motion, int *method, sb_outcome *out,
                               int *final_factored)
{
    sb_work *w = &pb->w;
    const int np = pb->np, nf = pb->nf, n = pb->n;
    double sigma, res, best;
    int m, best_motion = *motion, best_method = *method;
    sb_outcome best_out = *out;
    subsfm_status st;
    if (!*final_factored) {
        st = factor_current(pb, 1);
        if (st != SUBSFM_OK) return st;
        *final_factored = 1;
    }
    sigma = noise_level(w->s, pb->kmin, np, n, pb->o.noise_sigma);
    res = sf_sb_reprojection_rms(pb->x, np, nf, w->R, w->T, w->zeta);
    if (!(sigma > 0.0) || res <= SB_MISFIT * sigma) return SUBSFM_OK;
    best = res;
    save_solution(w, nf, n, np, 1);
    for (m = SUBSFM_MOTION_GENERAL; m <= SUBSFM_MOTION_LINEAR; ++m) {
        sb_outcome o2;
        int meth = method_for_motion(m, SUBSFM_SB_METHOD_AUTO, np);
        double r2;
        if (m == *motion || nf < min_frames(m)) continue;
        st = iterate(pb, m, meth, &o2, 0);
        if (st != SUBSFM_OK) continue;
        r2 = sf_sb_reprojection_rms(pb->x, np, nf, w->R, w->T, w->zeta);
        if (better_solution(r2, o2.converged, best, best_out.converged) && sf_all_positive_finite(w->zeta, np)) {
            best = r2;
            best_motion = m;
            best_method = meth;
            best_out = o2;
            save_solution(w, nf, n, np, 1);
        }
    }
    save_solution(w, nf, n, np, 0);
    *motion = best_motion;
    *method = best_method;
    *out = best_out;
    *final_factored = 0;
    return SUBSFM_OK;
}

/* Every motion type the frame count allows, keeping the converged solution
 * with the smallest reprojection residual; `failure` is returned when none
 * succeeds. */
static subsfm_status best_of_all_types(sb_problem *pb, int *motion, int *method, sb_outcome *out,
                                       subsfm_status failure)
{
    sb_work *w = &pb->w;
    const int np = pb->np, nf = pb->nf, n = pb->n;
    double best = HUGE_VAL;
    int m, found = 0;
    subsfm_status st = failure;
    for (m = SUBSFM_MOTION_GENERAL; m <= SUBSFM_MOTION_LINEAR; ++m) {
        sb_outcome o2;
        int meth = method_for_motion(m, SUBSFM_SB_METHOD_AUTO, np);
        double r2;
        if (nf < min_frames(m)) continue;
        st = iterate(pb, m, meth, &o2, 0);
        if (st != SUBSFM_OK || !sf_all_positive_finite(w->zeta, np)) continue;
        r2 = sf_sb_reprojection_rms(pb->x, np, nf, w->R, w->T, w->zeta);
        if (r2 < best) {
            best = r2;
            *motion = m;
            *method = meth;
            *out = o2;
            found = 1;
            save_solution(w, nf, n, np, 1);
        }
    }
    if (!found) return st != SUBSFM_OK ? st : failure;
    save_solution(w, nf, n, np, 0);
    return SUBSFM_OK;
}

/* RMS over frames 1..nf-1 of the image distance of point p under (1), as
 * sf_sb_reprojection_rms for one point (behind a camera: 1e3). */
static double point_reprojection_rms(const double *x, int np, int nf, const double *R, const double *T,
                                     double zeta_p, int p)
{
    double sum = 0.0;
    int i, a;
    for (i = 1; i < nf; ++i) {
        const double *u = x + ((size_t)i * np + p) * 2, *Ti = T + 3 * (i - 1);
        double v[3] = { x[2 * p], x[2 * p + 1], 1.0 }, w[3];
        for (a = 0; a < 3; ++a) v[a] -= Ti[a] * zeta_p;
        sf_mat3_apply(w, R + 9 * i, v);
        if (!(w[2] > 0.0)) { sum += 1e6; continue; }
        sum += (w[0] / w[2] - u[0]) * (w[0] / w[2] - u[0]) + (w[1] / w[2] - u[1]) * (w[1] / w[2] - u[1]);
    }
    return sqrt(sum / (nf - 1));
}

/* 1 when point p (frame-0 ray x_p, inverse depth zeta_p) has a positive
 * depth in every frame under (1): (R^i (x_p - T^i zeta_p))_z > 0. */
static int in_front_of_cameras(const double *x, int nf, const double *R, const double *T, double zeta_p, int p)
{
    int i, a;
    for (i = 1; i < nf; ++i) {
        double v[3] = { x[2 * p], x[2 * p + 1], 1.0 }, w[3];
        for (a = 0; a < 3; ++a) v[a] -= T[3 * (i - 1) + a] * zeta_p;
        sf_mat3_apply(w, R + 9 * i, v);
        if (!(w[2] > 0.0)) return 0;
    }
    return 1;
}

/* Far points, the driver's last check. A point near the focus of expansion
 * has almost no parallax: noise decides the sign of its unconstrained inverse
 * depth, and the linear step holds it at the floor SF_SB_FAR_RATIO mean(zeta)
 * (sf_sb_refit_floor). Every point below twice the floor (a non-positive
 * inverse depth from any method included) is set to the floor and counted in
 * *far; its own reprojection residual must then stay within SB_MISFIT times
 * the noise level (sigma_hat, or the solution's RMS residual when there is no
 * sigma_hat): a point whose data contradict a far depth as well contradict
 * every positive depth (a track that does not follow the rigid motion), and
 * the solve fails with SUBSFM_ERR_POINT_AT_INFINITY rather than invent one. */
static subsfm_status far_points_check(sb_problem *pb, double sigma, int *far)
{
    sb_work *w = &pb->w;
    const int np = pb->np, nf = pb->nf;
    double floor = 0.0, limit;
    int p;
    *far = 0;
    if (!sf_all_finite(w->zeta, np)) return SUBSFM_ERR_POINT_AT_INFINITY;
    for (p = 0; p < np; ++p) floor += w->zeta[p];
    floor *= SF_SB_FAR_RATIO / np;
    if (!(floor > 0.0)) return SUBSFM_ERR_POINT_AT_INFINITY;
    for (p = 0; p < np; ++p)
        if (!(w->zeta[p] >= 2.0 * floor)) {
            w->zeta[p] = floor;
            ++*far;
        }
    for (p = 0; p < np; ++p) /* in front of every camera (a far point always is) */
        if (!in_front_of_cameras(pb->x, nf, w->R, w->T, w->zeta[p], p)) return SUBSFM_ERR_POINT_AT_INFINITY;
    if (*far == 0) return SUBSFM_OK;
    if (*far == np) return SUBSFM_ERR_POINT_AT_INFINITY;
    limit = SB_MISFIT * (sigma > 0.0 ? sigma : sf_sb_reprojection_rms(pb->x, np, nf, w->R, w->T, w->zeta));
    for (p = 0; p < np; ++p)
        if (w->zeta[p] == floor && !(point_reprojection_rms(pb->x, np, nf, w->R, w->T, floor, p) <= limit))
            return SUBSFM_ERR_POINT_AT_INFINITY;
    return SUBSFM_OK;
}


void sf_sb_write_report(subsfm_sb_report *rep, const subsfm_sb_report *full)
{
    size_t size;
    if (rep == NULL) return;
    size = rep->struct_size;
    memcpy(rep, full, size);
    rep->struct_size = size;
}

subsfm_status sf_sb_solve_paper(double *R, double *T, double *Z, subsfm_sb_report *report,
                                const double *x, int nf, int np, const double *R_init,
                                const subsfm_sb_options *opts, void *workspace, size_t workspace_size)
{
    sb_problem pb;
    subsfm_sb_report rep;
    sf_arena arena;
    size_t needed = 0;
    sb_outcome out;
    subsfm_status st, final_status = SUBSFM_OK;
    int motion, method, i, p, final_factored = 0, factored = 0, far = 0;
    double sigma = 0.0;

    if (R == NULL || T == NULL || Z == NULL || x == NULL) return SUBSFM_ERR_NULL_POINTER;
    st = adopt_options(&pb.o, opts);
    if (st != SUBSFM_OK) return st;
    if (report != NULL && (report->struct_size < SF_SB_REPORT_FIRST_SIZE || report->struct_size > sizeof rep))
        return SUBSFM_ERR_BAD_STRUCT_SIZE;
    st = check_options(&pb.o);
    if (st != SUBSFM_OK) return st;
    st = check_sizes(nf, np, &pb.o);
    if (st != SUBSFM_OK) return st;
    st = measure(&needed, np, nf, pb.o.method, pb.o.motion, pb.o.multiple_b_count);
    if (st != SUBSFM_OK) return st;
    st = sf_workspace_check(workspace, workspace_size, needed);
    if (st != SUBSFM_OK) return st;
    sf_arena_init(&arena, workspace, workspace_size);
    st = sb_layout(&arena, &pb.w, np, nf, pb.o.method, pb.o.motion, pb.o.multiple_b_count);
    if (st != SUBSFM_OK) return st;
    if (arena.exhausted || arena.overflow) return SUBSFM_ERR_INTERNAL;
    st = check_input(x, nf, np, R_init, pb.w.order);
    if (st != SUBSFM_OK) return st;

    pb.x = x;
    pb.nf = nf;
    pb.np = np;
    pb.n = nf - 1;
    pb.kmin = 2 * np < pb.n ? 2 * np : pb.n;
    pb.R_init = R_init;
    for (p = 0; p < np; ++p) { pb.w.xs[p] = x[2 * p]; pb.w.ys[p] = x[2 * p + 1]; }
    for (i = 0; i < nf; ++i)
        for (p = 0; p < np; ++p) {
            const double *u = x + ((size_t)i * np + p) * 2;
            double nu = sqrt(u[0] * u[0] + u[1] * u[1] + 1.0);
            double n0 = sqrt(x[2 * p] * x[2 * p] + x[2 * p + 1] * x[2 * p + 1] + 1.0);
            pb.w.ray_weight[(size_t)i * np + p] = 1.0 / (nu * n0);
        }
    {
        size_t lwork = 0;
        st = sf_sb_annihilator_lwork(np, &lwork);
        if (st != SUBSFM_OK) return st;
        st = sf_sb_annihilator_factor(pb.w.qr, pb.w.qtau, pb.w.q1, pb.w.xs, pb.w.ys, np, pb.w.scratch, lwork);
        if (st != SUBSFM_OK) return st;
    }

    /* First factorization at the starting rotations: the rotation-only test
     * and the first guess of the motion type. */
    if (R_init != NULL) {
        memcpy(pb.w.R, R_init, sizeof(double) * 9 * (size_t)nf);
        sf_mat3_identity(pb.w.R);
    } else {
        st = rotations(&pb, 0);
        if (st != SUBSFM_OK) return st;
    }
    st = factor_current(&pb, 0);
    if (st != SUBSFM_OK) return st;
    {
        double edge = sqrt(2.0 * np - 3.0) + sqrt((double)pb.n);
        double limit = pb.o.noise_sigma > 0.0 ? SB_ROTATION_ONLY_FACTOR * pb.o.noise_sigma * edge : 1e-10;
        if (!(pb.w.s[0] > limit)) {
            /* translation not measurable: the T = 0 rotations (from the data, even
             * when R_init was given), T = 0, Z = 1 */
            st = rotations(&pb, 0);
            if (st != SUBSFM_OK) return st;
            memcpy(R, pb.w.R, sizeof(double) * 9 * (size_t)nf);
            memset(T, 0, sizeof(double) * 3 * (size_t)nf);
            for (p = 0; p < np; ++p) Z[p] = 1.0;
            subsfm_sb_report_init(&rep);
            rep.motion = SUBSFM_MOTION_ROTATION;
            rep.method = pb.o.method;
            for (i = 0; i < 3 && i < pb.kmin; ++i) rep.singular_values[i] = pb.w.s[i];
            rep.noise_level = pb.o.noise_sigma;
            rep.inliers = np;
            rep.residual = 0.0;
            {
                double *zt = pb.w.zeta;
                for (p = 0; p < np; ++p) zt[p] = 1.0;
                memset(pb.w.T, 0, sizeof(double) * 3 * (size_t)pb.n);
                rep.residual = sf_sb_reprojection_rms(x, np, nf, pb.w.R, pb.w.T, zt);
            }
            sf_sb_write_report(report, &rep);
            return SUBSFM_ROTATION_ONLY;
        }
    }

    motion = pb.o.motion != SUBSFM_MOTION_AUTO ? pb.o.motion : motion_of_method(pb.o.method);
    if (motion == SUBSFM_MOTION_AUTO) {
        int guess = detect_motion(pb.w.s, pb.kmin, np, pb.n, &pb.o, &sigma);
        int again;
        method = method_for_motion(guess, pb.o.method, np);
        st = solve_motion(&pb, guess, method, &out, 1, &factored);
        if (st == SUBSFM_OK && !factored) {
            st = factor_current(&pb, 1);
            if (st != SUBSFM_OK) return st;
        }
        again = st == SUBSFM_OK ? detect_motion(pb.w.s, pb.kmin, np, pb.n, &pb.o, &sigma) : SUBSFM_MOTION_AUTO;
        if (again != guess) {
            /* the converged singular values disagree with the first guess
             * (or its solver failed): solve once more with the type they show */
            if (again == SUBSFM_MOTION_AUTO) again = guess == SUBSFM_MOTION_GENERAL ? SUBSFM_MOTION_PLANAR : SUBSFM_MOTION_LINEAR;
            motion = again;
            method = method_for_motion(motion, pb.o.method, np);
            st = solve_motion(&pb, motion, method, &out, 0, &factored);
            final_factored = 0;
        } else {
            motion = guess;
            final_factored = st == SUBSFM_OK;
        }
        if (st == SUBSFM_OK && motion == SUBSFM_MOTION_PLANAR && pb.o.method == SUBSFM_SB_METHOD_AUTO) {
            /* A planar answer may be linear motion whose first rotations left a
             * second direction in H D W (measured: 2% of linear scenes at tau
             * 0.2-0.3, 1 px): try the linear solver and keep it when its
             * converged s2 is within the noise. */
            sb_outcome lin;
            int detected;
            memcpy(pb.w.saved_R, pb.w.R, sizeof(double) * 9 * (size_t)nf);
            memcpy(pb.w.saved_T, pb.w.T, sizeof(double) * 3 * (size_t)pb.n);
            memcpy(pb.w.saved_zeta, pb.w.zeta, sizeof(double) * np);
            st = iterate(&pb, SUBSFM_MOTION_LINEAR, SUBSFM_SB_METHOD_LINEAR, &lin, 0);
            if (st == SUBSFM_OK) st = factor_current(&pb, 1);
            detected = st == SUBSFM_OK ? detect_motion(pb.w.s, pb.kmin, np, pb.n, &pb.o, &sigma) : SUBSFM_MOTION_AUTO;
            if (detected == SUBSFM_MOTION_LINEAR) {
                motion = SUBSFM_MOTION_LINEAR;
                method = SUBSFM_SB_METHOD_LINEAR;
                out = lin;
                final_factored = 1;
            } else {
                final_factored = 0;
                memcpy(pb.w.R, pb.w.saved_R, sizeof(double) * 9 * (size_t)nf);
                memcpy(pb.w.T, pb.w.saved_T, sizeof(double) * 3 * (size_t)pb.n);
                memcpy(pb.w.zeta, pb.w.saved_zeta, sizeof(double) * np);
                st = SUBSFM_OK;
            }
        }
        if (st != SUBSFM_OK && pb.o.method == SUBSFM_SB_METHOD_AUTO) {
            /* the solvers of the detected types failed: the best of all types */
            st = best_of_all_types(&pb, &motion, &method, &out, st);
            final_factored = 0;
        } else if (st == SUBSFM_OK && pb.o.method == SUBSFM_SB_METHOD_AUTO) {
            st = fit_check(&pb, &motion, &method, &out, &final_factored);
        }
    } else {
        method = method_for_motion(motion, pb.o.method, np);
        st = solve_motion(&pb, motion, method, &out, 1, &factored);
        final_factored = factored;
    }
    if (st != SUBSFM_OK) return st;
    if (!out.converged) final_status = SUBSFM_NOT_CONVERGED;

    /* final factor for the report, from the converged rotations (unless the
     * detection just computed exactly this one) */
    if (!final_factored) {
        st = factor_current(&pb, 1);
        if (st != SUBSFM_OK) return st;
    }
    if (sigma == 0.0) sigma = noise_level(pb.w.s, pb.kmin, np, pb.n, pb.o.noise_sigma);
    if (!sf_all_finite(pb.w.T, 3 * (size_t)pb.n) || !sf_all_finite(pb.w.R, 9 * (size_t)nf))
        return SUBSFM_ERR_NO_CONVERGENCE;
    st = far_points_check(&pb, sigma, &far);
    if (st != SUBSFM_OK) return st;

    subsfm_sb_report_init(&rep);
    rep.motion = motion;
    rep.method = method;
    rep.iterations = out.iterations;
    rep.converged = out.converged;
    for (i = 0; i < 3 && i < pb.kmin; ++i) rep.singular_values[i] = pb.w.s[i];
    rep.residual = sf_sb_reprojection_rms(x, np, nf, pb.w.R, pb.w.T, pb.w.zeta);
    memcpy(rep.normal, out.normal, sizeof rep.normal);
    rep.noise_level = sigma;
    rep.far_points = far;
    rep.inliers = np;

    /* outputs: Z = 1/zeta with mean(Z) = 1 over the points that are not far,
     * T with the same scale */
    {
        double meanZ = 0.0, floor = far > 0 ? pb.w.zeta[0] : 0.0;
        for (p = 0; p < np; ++p)
            if (pb.w.zeta[p] < floor) floor = pb.w.zeta[p];
        for (p = 0; p < np; ++p)
            if (!(far > 0 && pb.w.zeta[p] == floor)) meanZ += 1.0 / pb.w.zeta[p];
        meanZ /= np - far;
        memcpy(R, pb.w.R, sizeof(double) * 9 * (size_t)nf);
        T[0] = T[1] = T[2] = 0.0;
        for (i = 0; i < 3 * pb.n; ++i) T[3 + i] = pb.w.T[i] / meanZ;
        for (p = 0; p < np; ++p) Z[p] = 1.0 / (pb.w.zeta[p] * meanZ);
    }
    sf_sb_write_report(report, &rep);
    return final_status;
}

/* The default pipeline where it applies, else the paper's path (no robust mode). */
subsfm_status sf_sb_solve_complete(double *R, double *T, double *Z, subsfm_sb_report *report,
                                   const double *x, int nf, int np, const double *R_init,
                                   const subsfm_sb_options *opts, void *workspace,
                                   size_t workspace_size)
{
    subsfm_sb_options o;
    subsfm_status st;
    if (R == NULL || T == NULL || Z == NULL || x == NULL) return SUBSFM_ERR_NULL_POINTER;
    st = adopt_and_check(&o, opts, nf, np);
    if (st != SUBSFM_OK) return st;
    if (report != NULL && (report->struct_size < SF_SB_REPORT_FIRST_SIZE ||
                           report->struct_size > sizeof(subsfm_sb_report)))
        return SUBSFM_ERR_BAD_STRUCT_SIZE;
    if (sf_sb_pipeline_applies_to(&o, np))   /* the default solve (sb_pipeline.c) */
        return sf_sb_pipeline_solve(R, T, Z, report, x, nf, np, R_init, &o, workspace,
                                    workspace_size);
    return sf_sb_solve_paper(R, T, Z, report, x, nf, np, R_init, &o, workspace, workspace_size);
}

subsfm_status subsfm_sb_solve(double *R, double *T, double *Z, subsfm_sb_report *report,
                              const double *x, int nf, int np, const double *R_init,
                              const subsfm_sb_options *opts, void *workspace, size_t workspace_size)
{
    subsfm_sb_options o;
    subsfm_status st;
    if (R == NULL || T == NULL || Z == NULL || x == NULL) return SUBSFM_ERR_NULL_POINTER;
    st = adopt_options(&o, opts);
    if (st != SUBSFM_OK) return st;
    if (o.robust == 1) /* the robust mode (sb_tracks.c, sb_robust.c) */
        return subsfm_sb_solve_visible(R, T, Z, NULL, report, x, NULL, nf, np, R_init, opts,
                                       workspace, workspace_size);
    return sf_sb_solve_complete(R, T, Z, report, x, nf, np, R_init, &o, workspace, workspace_size);
}
