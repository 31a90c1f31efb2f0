/* proj_robust.c - the robust mode of subsfm_proj_solve() (issue 13):
 * outlier tracks found by consensus over small track subsets and left out.
 *
 * 1. Consensus (least median of squares over tracks): robust_subsets
 *    subsets of k tracks (k = the fewest the sizes allow, plus one), drawn
 *    with the library's seeded generator, are each solved by the batch
 *    solver (at most 50 iterations); every track is triangulated with the
 *    subset's cameras (linear, the smallest eigenvector of the 4 x 4 normal
 *    matrix of its 2m DLT rows) and its residual r_j is the RMS of its 2m
 *    re-projection errors; the cameras with the least median r_j win.
 * 2. Reweighting: the tracks with r_j < c s (c = robust_threshold, s = the
 *    median r_j of the winner, then the inliers' sigma-hat (41)) are solved
 *    with the caller's options; the residuals are recomputed with the new
 *    cameras; repeated (at most 4 solves) until the inlier set is stable.
 * 3. Re-admission: a track left out of the last solve is judged by cameras
 *    fitted without it, an inlier by cameras fitted with it; with few tracks
 *    the difference is large (n = 15, m = 10: left-out inliers at 3-11
 *    times sigma-hat, the fitted ones below 1.1 times), and the inliers left
 *    out were the false alarms. So the left-out tracks are tried once more
 *    by the inliers' own rule, in increasing order of residual: solved with
 *    the inliers, a track joins them when its residual is then below c times
 *    the inliers' sigma-hat s (of the solve before any track joined: an
 *    outlier let in raises the new one) and the sum of squared errors grew
 *    by at most c^2 (2m - 3) s^2 (see readmit()); the new solve's outputs
 *    are kept; the first that does not join ends the stage (the rest lie
 *    further out).
 * Work is bounded by the options: robust_subsets solves of k tracks, as many
 * m n triangulations, 4 full solves and at most ROBUST_MAX_READMIT
 * re-admission solves. */
#include "projective/proj.h"
#include "core/linalg.h"
#include <math.h>
#include <string.h>

#define ROBUST_SUBSET_ITERATIONS 50
#define ROBUST_MAX_SOLVES 4
#define ROBUST_MAX_READMIT 8

typedef struct robust_layout {
    double *u_sub;        /* m x n x 2: the tracks of a subset or inlier set */
    double *P_hyp;        /* m x 12 */
    double *P_best;       /* m x 12 */
    double *X_sub;        /* 4 x n */
    double *dep_sub;      /* m x n */
    double *r;            /* n track residuals */
    int *order;           /* n tracks in increasing order of residual */
    int *pick;            /* n chosen track indices */
    unsigned char *in;    /* n inlier flags */
    unsigned char *in_prev;
} robust_layout;

static void robust_layout_compute(sf_arena *a, robust_layout *R, int m, int n)
{
    size_t mn = sf_size_mul((size_t)m, (size_t)n, &a->overflow);
    R->u_sub = sf_arena_doubles(a, sf_size_mul(mn, 2, &a->overflow));
    R->P_hyp = sf_arena_doubles(a, (size_t)m * 12);
    R->P_best = sf_arena_doubles(a, (size_t)m * 12);
    R->X_sub = sf_arena_doubles(a, (size_t)n * 4);
    R->dep_sub = sf_arena_doubles(a, mn);
    R->r = sf_arena_doubles(a, (size_t)n);
    R->order = sf_arena_ints(a, (size_t)n);
    R->pick = sf_arena_ints(a, (size_t)n);
    R->in = (unsigned char *)sf_arena_bytes(a, (size_t)n, 1);
    R->in_prev = (unsigned char *)sf_arena_bytes(a, (size_t)n, 1);
}

/* Bytes of the robust buffers, rounded to 64 so that the dense region after
 * them stays aligned. */
static size_t robust_bytes(int m, int n)
{
    sf_arena a;
    robust_layout R;
    size_t t;
    sf_arena_measure(&a);
    robust_layout_compute(&a, &R, m, n);
    t = sf_arena_total(&a);
    if (t == SIZE_MAX || t > SIZE_MAX - 64) return SIZE_MAX;
    return (t + 63) / 64 * 64;
}

size_t sf_proj_robust_extra_bytes(int m, int n, const subsfm_proj_options *o)
{
    (void)o;
    return robust_bytes(m, n);
}

/* The fewest tracks with d = 2mk - 3k - 11m + 15 > 0 and k >= 6, plus one. */
static int subset_size(int m)
{
    int k = 6;
    while (2.0 * m * k - 3.0 * k - 11.0 * m + 15.0 <= 0.0) ++k;
    return k + 1;
}

/* The tracks idx[0..k) of u into u_sub (m x k x 2). */
static void gather_tracks(double *u_sub, const double *u, const int *idx, int k, int m, int n)
{
    int i, t;
    for (i = 0; i < m; ++i)
        for (t = 0; t < k; ++t) {
            u_sub[((size_t)i * k + t) * 2] = u[((size_t)i * n + idx[t]) * 2];
            u_sub[((size_t)i * k + t) * 2 + 1] = u[((size_t)i * n + idx[t]) * 2 + 1];
        }
}

void sf_proj_dlt_add_view(double N[16], const double P[12], const double u[2])
{
    int row, a, b;
    for (row = 0; row < 2; ++row) {
        double v[4], norm = 0.0;
        for (a = 0; a < 4; ++a) {
            v[a] = u[row] * P[8 + a] - P[4 * row + a];
            norm += v[a] * v[a];
        }
        if (!(norm > 0.0)) continue;
        for (a = 0; a < 4; ++a)
            for (b = 0; b < 4; ++b) N[a * 4 + b] += v[a] * v[b] / norm;
    }
}

/* Linear triangulation of track j with cameras P: X (4) the smallest
 * eigenvector of the normal matrix of the rows u P_3 - P_1, v P_3 - P_2
 * (each normalised), by inverse iteration; returns the track's RMS
 * re-projection error (INFINITY when a projection is at infinity). */
static double track_residual(double Xj[4], const double *P, const double *u, int m, int n, int j)
{
    double N[16] = { 0.0 }, x[4] = { 0.0, 0.0, 0.0, 1.0 }, tr = 0.0, ss = 0.0;
    int i, a, it;
    for (i = 0; i < m; ++i) sf_proj_dlt_add_view(N, P + (size_t)12 * i, u + ((size_t)i * n + j) * 2);
    for (a = 0; a < 4; ++a) tr += N[a * 4 + a];
    /* a shift below 0 keeps the factor positive definite noise-free */
    for (a = 0; a < 4; ++a) N[a * 4 + a] += 1e-12 * tr;
    if (sf_cholesky(4, N, 4) != SUBSFM_OK) return INFINITY;
    for (it = 0; it < 6; ++it) {
        double norm = 0.0;
        if (sf_cholesky_solve(4, 1, N, 4, x, 4) != SUBSFM_OK) return INFINITY;
        for (a = 0; a < 4; ++a) norm += x[a] * x[a];
        norm = sqrt(norm);
        if (!(norm > 0.0) || !isfinite(norm)) return INFINITY;
        for (a = 0; a < 4; ++a) x[a] /= norm;
    }
    for (i = 0; i < m; ++i) {
        const double *Pi = P + (size_t)12 * i, *uij = u + ((size_t)i * n + j) * 2;
        double p[3];
        for (a = 0; a < 3; ++a) p[a] = Pi[4 * a] * x[0] + Pi[4 * a + 1] * x[1] + Pi[4 * a + 2] * x[2] + Pi[4 * a + 3] * x[3];
        if (!(fabs(p[2]) > 0.0)) return INFINITY;
        p[0] = p[0] / p[2] - uij[0];
        p[1] = p[1] / p[2] - uij[1];
        ss += p[0] * p[0] + p[1] * p[1];
    }
    if (Xj) memcpy(Xj, x, sizeof x);
    return sqrt(ss / (2.0 * m));
}

static int less_double(const void *ctx, int a, int b)
{
    const double *v = (const double *)ctx;
    return v[a] < v[b];
}

/* Residuals of every track for cameras P into R->r; returns their median. */
static double residuals_median(const robust_layout *R, const double *P, const double *u, int m, int n)
{
    int j;
    for (j = 0; j < n; ++j) {
        R->r[j] = track_residual(NULL, P, u, m, n, j);
        R->pick[j] = j;
    }
    sf_sort_indices(R->pick, n, less_double, R->r);
    return R->r[R->pick[n / 2]];
}

/* k distinct tracks drawn uniformly (partial Fisher-Yates over pick). */
static void draw_subset(int *pick, int k, int n, sf_rng *g)
{
    int t;
    for (t = 0; t < n; ++t) pick[t] = t;
    for (t = 0; t < k; ++t) {
        int s = t + (int)(sf_rng_uniform(g) * (n - t));
        int tmp;
        if (s >= n) s = n - 1;
        tmp = pick[t], pick[t] = pick[s], pick[s] = tmp;
    }
}

/* Stage 1: the cameras of the subset with the least median track residual
 * into R->P_best; returns that median (INFINITY when no subset solved). */
static double consensus(const robust_layout *R, const double *u, int m, int n, const subsfm_proj_options *o,
                        void *dense, size_t dense_size)
{
    subsfm_proj_options so = *o;
    sf_rng g;
    int k = subset_size(m), s;
    double best = INFINITY;
    so.robust = 0;
    so.inlier_mask = NULL;
    so.max_iterations = o->max_iterations < ROBUST_SUBSET_ITERATIONS ? o->max_iterations : ROBUST_SUBSET_ITERATIONS;
    sf_rng_seed(&g, o->robust_seed);
    for (s = 0; s < o->robust_subsets; ++s) {
        subsfm_proj_info info;
        double med;
        int sub[64];
        draw_subset(R->pick, k, n, &g);
        memcpy(sub, R->pick, sizeof(int) * (size_t)k);
        gather_tracks(R->u_sub, u, sub, k, m, n);
        if (sf_proj_solve_dense(R->P_hyp, NULL, NULL, NULL, &info, R->u_sub, m, k, &so, dense, dense_size) < 0)
            continue;
        med = residuals_median(R, R->P_hyp, u, m, n);
        if (med < best) {
            best = med;
            memcpy(R->P_best, R->P_hyp, sizeof(double) * (size_t)m * 12);
        }
    }
    return best;
}

/* The inlier flags for threshold t; returns their count. */
static int select_inliers(unsigned char *in, const double *r, int n, double t)
{
    int j, c = 0;
    for (j = 0; j < n; ++j) {
        in[j] = r[j] < t;
        c += in[j];
    }
    return c;
}

/* Outputs for the final inlier solve held in R (P_hyp, X_sub, dep_sub). */
static void write_robust_outputs(double *P, double *X, double *depths, const robust_layout *R, const double *u,
                                 int m, int n, int count)
{
    int i, j, c, t = 0;
    if (P) memcpy(P, R->P_hyp, sizeof(double) * (size_t)m * 12);
    for (j = 0; j < n; ++j) {
        if (R->in[j]) {
            if (X)
                for (c = 0; c < 4; ++c) X[(size_t)c * n + j] = R->X_sub[(size_t)c * count + t];
            if (depths)
                for (i = 0; i < m; ++i) depths[(size_t)i * n + j] = R->dep_sub[(size_t)i * count + t];
            ++t;
        } else {
            double x[4] = { 0.0, 0.0, 0.0, 0.0 };
            track_residual(x, R->P_hyp, u, m, n, j);
            if (X)
                for (c = 0; c < 4; ++c) X[(size_t)c * n + j] = x[c];
            if (depths)
                for (i = 0; i < m; ++i) depths[(size_t)i * n + j] = 0.0;
        }
    }
}

/* The solve of the tracks flagged in R->in (P_hyp, X_sub, dep_sub, history,
 * out); returns its status. */
static subsfm_status solve_flagged(const robust_layout *R, double *history, subsfm_proj_info *out, const double *u,
                                   int m, int n, const subsfm_proj_options *fo, void *dense, size_t dense_size)
{
    int j, count = 0;
    for (j = 0; j < n; ++j)
        if (R->in[j]) R->pick[count++] = j;
    gather_tracks(R->u_sub, u, R->pick, count, m, n);
    return sf_proj_solve_dense(R->P_hyp, R->X_sub, R->dep_sub, history, out, R->u_sub, m, count, fo, dense,
                               dense_size);
}

/* The sum of squared errors behind sigma-hat (41) of a solve of k tracks. */
static double solve_sse(double sigma_hat, int m, int k)
{
    return sigma_hat * sigma_hat * (2.0 * m * k - 3.0 * k - 11.0 * m + 15.0);
}

/* Stage 3 on the last solve (status st, its residuals in R->r, `count`
 * tracks): the left-out tracks tried in increasing order of residual. A
 * track joins when, solved with the inliers, its own residual is below c
 * times the inliers' sigma-hat s and the sum of squared errors grows by at
 * most c^2 (2m - 3) s^2 (an inlier adds 2m errors and 3 unknowns: (2m - 3)
 * s^2 on average; an outlier fitted with few tracks bends the cameras
 * towards itself, which its own residual alone hides). s is the scale before
 * any track joined. On return the outputs in R are those of the last solve
 * of R->in. */
static subsfm_status readmit(const robust_layout *R, double *history, subsfm_proj_info *out, const double *u,
                             int m, int n, int count, const subsfm_proj_options *fo, double c, subsfm_status st,
                             void *dense, size_t dense_size)
{
    const double s = out->sigma_hat, limit = c * s, growth = c * c * (2.0 * m - 3.0) * s * s;
    double sse = solve_sse(s, m, count);
    int j, t, tried = 0;
    for (j = 0; j < n; ++j) R->order[j] = j;
    sf_sort_indices(R->order, n, less_double, R->r);
    for (t = 0; t < n && tried < ROBUST_MAX_READMIT; ++t) {
        subsfm_status trial;
        j = R->order[t];
        if (R->in[j]) continue;
        ++tried;
        R->in[j] = 1;
        trial = solve_flagged(R, history, out, u, m, n, fo, dense, dense_size);
        if (trial >= 0 && track_residual(NULL, R->P_hyp, u, m, n, j) < limit &&
            solve_sse(out->sigma_hat, m, count + 1) - sse <= growth) {
            st = trial;
            sse = solve_sse(out->sigma_hat, m, ++count);
            continue;
        }
        /* j stays out, and so do the tracks further out: the outputs of
         * the inlier set again */
        R->in[j] = 0;
        return solve_flagged(R, history, out, u, m, n, fo, dense, dense_size);
    }
    return st;
}

subsfm_status sf_proj_solve_robust(double *P, double *X, double *depths, double *history,
                                   subsfm_proj_info *out, const double *u, int m, int n,
                                   const subsfm_proj_options *o, void *work, size_t work_size)
{
    robust_layout R;
    sf_arena a;
    subsfm_proj_options fo = *o;
    size_t extra = robust_bytes(m, n);
    void *dense = (unsigned char *)work + extra;
    size_t dense_size = work_size - extra;
    subsfm_status st = SUBSFM_ERR_DEGENERATE;
    double scale;
    int round, count = 0, j, kmin = subset_size(m) - 1;
    sf_arena_init(&a, work, extra);
    robust_layout_compute(&a, &R, m, n);
    if (a.exhausted || a.overflow) return SUBSFM_ERR_INTERNAL;
    scale = consensus(&R, u, m, n, o, dense, dense_size);
    if (!(scale < INFINITY)) return SUBSFM_ERR_DEGENERATE;
    residuals_median(&R, R.P_best, u, m, n);
    fo.robust = 0;
    fo.inlier_mask = NULL;
    memset(R.in_prev, 2, (size_t)n);
    for (round = 0; round < ROBUST_MAX_SOLVES; ++round) {
        count = select_inliers(R.in, R.r, n, o->robust_threshold * scale);
        if (count < kmin) return SUBSFM_ERR_DEGENERATE;
        if (round > 0 && memcmp(R.in, R.in_prev, (size_t)n) == 0) break;
        memcpy(R.in_prev, R.in, (size_t)n);
        for (j = 0, count = 0; j < n; ++j)
            if (R.in[j]) R.pick[count++] = j;
        gather_tracks(R.u_sub, u, R.pick, count, m, n);
        st = sf_proj_solve_dense(R.P_hyp, R.X_sub, R.dep_sub, history, out, R.u_sub, m, count, &fo, dense,
                                 dense_size);
        if (st < 0) return st;
        for (j = 0; j < n; ++j) R.r[j] = track_residual(NULL, R.P_hyp, u, m, n, j);
        /* the inliers' sigma-hat is per coordinate; a track's RMS residual
         * is about sqrt((2m - 3) / 2m) of it: the same scale */
        scale = out->sigma_hat > 0.0 ? out->sigma_hat : scale;
    }
    /* the inlier set the last solve used, and its residuals */
    memcpy(R.in, R.in_prev, (size_t)n);
    for (j = 0, count = 0; j < n; ++j) count += R.in[j];
    st = readmit(&R, history, out, u, m, n, count, &fo, o->robust_threshold, st, dense, dense_size);
    if (st < 0) return st;
    for (j = 0, count = 0; j < n; ++j) count += R.in[j];
    write_robust_outputs(P, X, depths, &R, u, m, n, count);
    if (o->inlier_mask) memcpy(o->inlier_mask, R.in, (size_t)n);
    out->inliers = count;
    return st;
}
