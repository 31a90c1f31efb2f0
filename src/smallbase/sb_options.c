/* sb_options.c - the options of subsfm_sb_solve, their defaults and checks,
 * the rules between motion types and methods, and the input checks
 * (validate everything before computing: sb_solve.c). */
#include "smallbase/sb_driver.h"
#include "smallbase/sb_tracks.h"
#include "smallbase/planar.h"
#include <limits.h>
#include <math.h>
#include <stddef.h>
#include <string.h>

/* Detection thresholds (multiples of the noise edge sigma_hat e), chosen
 * from measurements on the Table 1 generator: see bench/bench_smallbase.c
 * and notes/README-smallbase.md. */
#define SB_DEFAULT_GENERAL_THRESHOLD 1.2
#define SB_DEFAULT_PLANAR_THRESHOLD 1.5
#define SB_MAX_COORDINATE 1e4
/* Restarts of a planar solve that misfits (solve_motion, measured there). */
#define SB_PLANAR_RESTARTS 6
/* The published layouts of subsfm_sb_options: 0.1.0 (ends with seed),
 * planar_restarts appended, select and refine_iterations appended, robust and
 * robust_hypotheses appended (the current one). */
static const size_t sb_option_layouts[4] = { SF_SB_OPTIONS_FIRST_SIZE, offsetof(subsfm_sb_options, select),
                                             offsetof(subsfm_sb_options, robust), sizeof(subsfm_sb_options) };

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
    o->robust = SUBSFM_SB_ROBUST_AUTO;
    o->robust_hypotheses = SB_ROBUST_HYPOTHESES;
}

void subsfm_sb_report_init(subsfm_sb_report *r)
{
    if (r == NULL) return;
    memset(r, 0, sizeof *r);
    r->struct_size = sizeof *r;
}

/* ---- Options ------------------------------------------------------------------------ */

subsfm_status sf_sb_adopt_options(subsfm_sb_options *o, const subsfm_sb_options *caller)
{
    subsfm_sb_options defaults;
    subsfm_sb_options_init(&defaults);
    if (caller == NULL) { *o = defaults; return SUBSFM_OK; }
    return sf_options_adopt_layouts(o, &defaults, caller, sb_option_layouts, 4);
}

int sf_sb_is_planar_method(int m)
{
    return m >= SUBSFM_SB_METHOD_SINGLE_B && m <= SUBSFM_SB_METHOD_HYBRID;
}

/* The motion type a method implies, or AUTO when it works with any. */
int sf_sb_motion_of_method(int m)
{
    if (m == SUBSFM_SB_METHOD_GENERAL) return SUBSFM_MOTION_GENERAL;
    if (m == SUBSFM_SB_METHOD_LINEAR) return SUBSFM_MOTION_LINEAR;
    if (sf_sb_is_planar_method(m)) return SUBSFM_MOTION_PLANAR;
    return SUBSFM_MOTION_AUTO;
}

subsfm_status sf_sb_check_options(const subsfm_sb_options *o)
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
    if (o->robust < SUBSFM_SB_ROBUST_OFF || o->robust > SUBSFM_SB_ROBUST_AUTO) return SUBSFM_ERR_BAD_OPTION;
    if (o->robust_hypotheses < 1 || o->robust_hypotheses > SB_ROBUST_HYPOTHESES_MAX) return SUBSFM_ERR_BAD_OPTION;
    implied = sf_sb_motion_of_method(o->method);
    if (implied != SUBSFM_MOTION_AUTO && o->motion != SUBSFM_MOTION_AUTO && o->motion != implied)
        return SUBSFM_ERR_BAD_OPTION;
    return SUBSFM_OK;
}

int sf_sb_min_frames(int motion)
{
    if (motion == SUBSFM_MOTION_GENERAL) return 4;
    if (motion == SUBSFM_MOTION_PLANAR) return 3;
    return 2;
}

/* The method for a motion type when the caller left it to the library. */
int sf_sb_method_for_motion(int motion, int method_opt, int np)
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
int sf_sb_planar_possible(int motion_opt, int method_opt, int np)
{
    if (sf_sb_is_planar_method(method_opt)) return 1;
    if (method_opt != SUBSFM_SB_METHOD_AUTO) return 0;
    if (motion_opt == SUBSFM_MOTION_GENERAL || motion_opt == SUBSFM_MOTION_LINEAR) return 0;
    return sf_sb_method_for_motion(SUBSFM_MOTION_PLANAR, SUBSFM_SB_METHOD_AUTO, np) == SUBSFM_SB_METHOD_HYBRID;
}

subsfm_status sf_sb_check_sizes(int nf, int np, const subsfm_sb_options *o)
{
    int forced = o->motion != SUBSFM_MOTION_AUTO ? o->motion : sf_sb_motion_of_method(o->method);
    if (nf < 2 || np < SUBSFM_SB_MIN_POINTS) return SUBSFM_ERR_BAD_SIZE;
    if (forced != SUBSFM_MOTION_AUTO && nf < sf_sb_min_frames(forced)) return SUBSFM_ERR_BAD_SIZE;
    /* LAPACK and BLAS index with int. No path holds an np x np matrix: the
     * largest are A (2np x (nf - 1)) and the point blocks of the depth step,
     * the refit and the planar systems (np x 20, np x 10 m, 3np x 10, indexed
     * with size_t; LAPACK and BLAS see 3 np rows at most), so 2 np nf must
     * stay below INT_MAX. These are limits of the API (SUBSFM_ERR_BAD_SIZE);
     * SUBSFM_ERR_SIZE_OVERFLOW is for byte counts that do not fit in size_t. */
    if (np > SUBSFM_SB_MAX_POINTS || nf > SUBSFM_SB_MAX_FRAMES) return SUBSFM_ERR_BAD_SIZE;
    if (np > INT_MAX / 2 / nf) return SUBSFM_ERR_BAD_SIZE; /* 2 np nf > INT_MAX, without a product that wraps a 32-bit size_t */
    return SUBSFM_OK;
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

subsfm_status sf_sb_check_input(const double *x, int nf, int np, const double *R_init, int *order)
{
    const size_t count = (size_t)nf * np * 2;
    size_t i;
    int moved = 0, f;
    if (!sf_all_finite(x, count)) return SUBSFM_ERR_NONFINITE;
    if (R_init != NULL) {
        /* R_init[0] is ignored (frame 0 is the identity): not even read */
        if (!sf_all_finite(R_init + 9, 9 * ((size_t)nf - 1))) return SUBSFM_ERR_NONFINITE;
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

