/* projective_tracks.c - entry points over whole sets of incomplete tracks
 * with the cameras fixed: the optimal triangulation of every track
 * (subsfm_proj_triangulate_visible; the per-track solver is
 * projective_triangulate.c). */
#include "projective.h"
#include "core/linalg.h"
#include <math.h>

typedef struct tri_layout {
    double *Pk;   /* [m][12]: the cameras of one track's views */
    double *uk;   /* [m][2]: its observations */
    double *Xn;   /* [4][n]: the result, copied out at the end */
    double *cost; /* [n] */
    double *eig;  /* the 4 x 4 eigen-solver's work */
    size_t lwork;
} tri_layout;

static void tri_layout_compute(sf_arena *a, tri_layout *L, int m, int n)
{
    if (sf_sym_eig_lwork('V', 4, &L->lwork) != SUBSFM_OK) a->overflow = 1;
    L->Pk = sf_arena_doubles(a, sf_size_mul((size_t)m, 12, &a->overflow));
    L->uk = sf_arena_doubles(a, sf_size_mul((size_t)m, 2, &a->overflow));
    L->Xn = sf_arena_doubles(a, sf_size_mul((size_t)n, 4, &a->overflow));
    L->cost = sf_arena_doubles(a, (size_t)n);
    L->eig = sf_arena_doubles(a, L->lwork);
}

static subsfm_status tri_sizes_ok(int m, int n)
{
    if (m < 2 || n < 1) return SUBSFM_ERR_BAD_SIZE;
    if (m > 100000 || n > 100000000 || (double)m * n > 2e9) return SUBSFM_ERR_BAD_SIZE;
    return SUBSFM_OK;
}

subsfm_status subsfm_proj_triangulate_workspace_size(size_t *bytes, int m, int n)
{
    sf_arena a;
    tri_layout L;
    subsfm_status st;
    if (bytes == NULL) return SUBSFM_ERR_NULL_POINTER;
    st = tri_sizes_ok(m, n);
    if (st != SUBSFM_OK) return st;
    sf_arena_measure(&a);
    tri_layout_compute(&a, &L, m, n);
    if (a.overflow) return SUBSFM_ERR_SIZE_OVERFLOW;
    *bytes = sf_arena_total(&a);
    return SUBSFM_OK;
}

/* Every mask entry 0 or 1, every observed u and every camera finite. */
static subsfm_status tri_check_inputs(const double *u, const unsigned char *visible, const double *P,
                                      const double *X_start, int m, int n)
{
    size_t k, mn = (size_t)m * n;
    if (visible != NULL)
        for (k = 0; k < mn; ++k)
            if (visible[k] > 1) return SUBSFM_ERR_BAD_OPTION;
    if (!sf_all_finite(P, 12 * (size_t)m)) return SUBSFM_ERR_NONFINITE;
    if (X_start != NULL && !sf_all_finite(X_start, 4 * (size_t)n)) return SUBSFM_ERR_NONFINITE;
    for (k = 0; k < mn; ++k)
        if ((visible == NULL || visible[k]) &&
            !(fabs(u[2 * k]) <= SF_REFINE_MAX_OBSERVATION && fabs(u[2 * k + 1]) <= SF_REFINE_MAX_OBSERVATION))
            return SUBSFM_ERR_NONFINITE;
    return SUBSFM_OK;
}

/* Gathers track j's views into L->Pk, L->uk; returns their count. */
static int gather_track(const tri_layout *L, const double *u, const unsigned char *visible, const double *P,
                        int m, int n, int j)
{
    int i, k = 0, q;
    for (i = 0; i < m; ++i) {
        const size_t e = (size_t)i * n + j;
        if (visible != NULL && !visible[e]) continue;
        for (q = 0; q < 12; ++q) L->Pk[12 * (size_t)k + q] = P[12 * (size_t)i + q];
        L->uk[2 * k] = u[2 * e];
        L->uk[2 * k + 1] = u[2 * e + 1];
        ++k;
    }
    return k;
}

/* Triangulates every track into L->Xn, L->cost; SUBSFM_ERR_POINT_AT_INFINITY
 * when some track has no admissible point. */
static subsfm_status triangulate_tracks(const tri_layout *L, const double *u, const unsigned char *visible,
                                        const double *P, const double *X_start, int m, int n)
{
    int j, q;
    for (j = 0; j < n; ++j) {
        double X[4], X0[4];
        const int k = gather_track(L, u, visible, P, m, n, j);
        for (q = 0; q < 4; ++q) L->Xn[(size_t)q * n + j] = 0.0;
        L->cost[j] = 0.0;
        if (k < 2) continue;
        if (X_start != NULL)
            for (q = 0; q < 4; ++q) X0[q] = X_start[(size_t)q * n + j];
        L->cost[j] = sf_proj_track_optimal(X, L->Pk, L->uk, k, X_start != NULL ? X0 : NULL, L->eig, L->lwork);
        if (!(L->cost[j] < INFINITY)) return SUBSFM_ERR_POINT_AT_INFINITY;
        for (q = 0; q < 4; ++q) L->Xn[(size_t)q * n + j] = X[q];
    }
    return SUBSFM_OK;
}

subsfm_status subsfm_proj_triangulate_visible(double *X, double *track_cost, const double *u,
                                              const unsigned char *visible, const double *P,
                                              const double *X_start, int m, int n, void *work,
                                              size_t work_size)
{
    sf_arena a;
    tri_layout L;
    subsfm_status st;
    size_t k;
    if (X == NULL || u == NULL || P == NULL || work == NULL) return SUBSFM_ERR_NULL_POINTER;
    st = tri_sizes_ok(m, n);
    if (st != SUBSFM_OK) return st;
    sf_arena_measure(&a);
    tri_layout_compute(&a, &L, m, n);
    st = sf_workspace_check(work, work_size, a.overflow ? (size_t)-1 : sf_arena_total(&a));
    if (st != SUBSFM_OK) return st;
    st = tri_check_inputs(u, visible, P, X_start, m, n);
    if (st != SUBSFM_OK) return st;
    sf_arena_init(&a, work, work_size);
    tri_layout_compute(&a, &L, m, n);
    if (a.exhausted || a.overflow) return SUBSFM_ERR_INTERNAL;
    st = triangulate_tracks(&L, u, visible, P, X_start, m, n);
    if (st != SUBSFM_OK) return st;
    for (k = 0; k < 4 * (size_t)n; ++k) X[k] = L.Xn[k];
    if (track_cost != NULL)
        for (k = 0; k < (size_t)n; ++k) track_cost[k] = L.cost[k];
    return SUBSFM_OK;
}
