/* tracks.c - checks on the observations that both refinements share: the
 * range of an observed coordinate, and the number of distinct tracks (a
 * track repeated bit for bit adds residuals but no information: two copies
 * of one point pull on the cameras exactly as one copy weighted twice). */
#include "refine.h"
#include <math.h>

/* Tracks in the dense layout obs[nf][np][2] with an optional mask
 * visible[nf][np] (NULL: all observed). */
typedef struct track_table {
    const double *obs;
    const unsigned char *visible;
    int nf, np;
} track_table;

static int seen(const track_table *t, size_t k) { return t->visible == NULL || t->visible[k] != 0; }

/* Lexicographic order of tracks a and b over the frames: first whether the
 * frame observes the track, then its two coordinates (unobserved entries
 * compare equal: they are never read). -1, 0 or 1. */
static int track_compare(const track_table *t, int a, int b)
{
    int i, c;
    for (i = 0; i < t->nf; ++i) {
        size_t ka = (size_t)i * t->np + a, kb = (size_t)i * t->np + b;
        int sa = seen(t, ka), sb = seen(t, kb);
        if (sa != sb) return sa < sb ? -1 : 1;
        if (!sa) continue;
        for (c = 0; c < 2; ++c) {
            double u = t->obs[2 * ka + c], v = t->obs[2 * kb + c];
            if (u != v) return u < v ? -1 : 1;
        }
    }
    return 0;
}

static int track_less(const void *ctx, int a, int b)
{
    return track_compare((const track_table *)ctx, a, b) < 0;
}

void sf_refine_distinct_tracks(int *n_distinct, long *obs_distinct, int *order, const double *obs,
                               const unsigned char *visible, int nf, int np)
{
    track_table t;
    int q, i;
    t.obs = obs;
    t.visible = visible;
    t.nf = nf;
    t.np = np;
    sf_sort_indices(order, np, track_less, &t);
    *n_distinct = 0;
    *obs_distinct = 0;
    for (q = 0; q < np; ++q) {
        int p = order[q];
        if (q > 0 && track_compare(&t, order[q - 1], p) == 0) continue; /* a copy */
        ++*n_distinct;
        for (i = 0; i < nf; ++i) *obs_distinct += seen(&t, (size_t)i * np + p);
    }
}

subsfm_status sf_refine_check_distinct_tracks(int *order, const double *obs,
                                              const unsigned char *visible, int nf, int np,
                                              long camera_unknowns)
{
    int nd;
    long od;
    sf_refine_distinct_tracks(&nd, &od, order, obs, visible, nf, np);
    if (2 * od < camera_unknowns + 3L * nd) return SUBSFM_ERR_DEGENERATE;
    return SUBSFM_OK;
}

int sf_refine_observations_usable(const double *obs, const unsigned char *visible, int nf, int np)
{
    size_t k, nobs = (size_t)nf * np;
    for (k = 0; k < nobs; ++k) {
        if (visible != NULL && !visible[k]) continue;
        /* !(|v| <= bound) is also true for NaN */
        if (!(fabs(obs[2 * k]) <= SF_REFINE_MAX_OBSERVATION) ||
            !(fabs(obs[2 * k + 1]) <= SF_REFINE_MAX_OBSERVATION))
            return 0;
    }
    return 1;
}

/* ---- the calibrated mask's rules (subsfm_refine_solve_visible(), header) ---- */

/* Fewest points a moving frame must observe: 3 give 6 residuals for its 6 pose
 * unknowns (5 planar), the count of a calibrated resection (P3P). */
#define SF_REFINE_MIN_POINTS_PER_FRAME 3

subsfm_status sf_refine_check_calibrated_mask(const unsigned char *visible, int nf, int np, long unknowns)
{
    size_t k, nobs = (size_t)nf * np;
    long observed = 0;
    int i, p;
    if (visible == NULL) return SUBSFM_OK;
    /* the values first, so that a bad value is BAD_OPTION whatever else is wrong */
    for (p = 0; p < np; ++p)
        if (visible[p] != 1) return SUBSFM_ERR_BAD_OPTION; /* frame 0 holds the depths */
    for (k = (size_t)np; k < nobs; ++k)
        if (visible[k] > 1) return SUBSFM_ERR_BAD_OPTION;
    for (i = 1; i < nf; ++i) {
        int seen = 0;
        for (p = 0; p < np; ++p) seen += visible[(size_t)i * np + p];
        if (seen < SF_REFINE_MIN_POINTS_PER_FRAME) return SUBSFM_ERR_DEGENERATE;
        observed += seen;
    }
    for (p = 0; p < np; ++p) {
        int seen = 0;
        for (i = 1; i < nf && !seen; ++i) seen = visible[(size_t)i * np + p];
        if (!seen) return SUBSFM_ERR_DEGENERATE; /* a ray alone: its depth is free */
    }
    observed += np;
    if (2 * observed < unknowns + 3L * np) return SUBSFM_ERR_BAD_SIZE;
    return SUBSFM_OK;
}

/* ---- observation lists of the engine (refine.h, sf_lm_obs) ------------------ */

size_t sf_lm_obs_count(const unsigned char *visible, int nf, int np)
{
    size_t k, n = 0, nobs = (size_t)nf * np;
    if (visible == NULL) return nobs;
    for (k = 0; k < nobs; ++k) n += visible[k] != 0;
    return n;
}

void sf_lm_obs_layout(sf_arena *a, int np, size_t n_obs, sf_lm_obs *o)
{
    o->n_obs = n_obs;
    o->first = (size_t *)sf_arena_bytes(a, sf_size_add((size_t)np, 1, &a->overflow), sizeof(size_t));
    o->cam = sf_arena_ints(a, n_obs);
}

void sf_lm_obs_build(sf_lm_obs *o, const unsigned char *visible, int nf, int np)
{
    size_t k = 0;
    int i, p;
    for (p = 0; p < np; ++p) {
        o->first[p] = k;
        for (i = 0; i < nf; ++i)
            if (visible == NULL || visible[(size_t)i * np + p]) o->cam[k++] = i;
    }
    o->first[np] = k;
    o->n_obs = k;
}
