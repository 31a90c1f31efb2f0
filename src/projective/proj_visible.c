/* proj_visible.c - the iterative factorization of paper 001 on incomplete
 * tracks (issue 13): u[i][j] observed only where visible[i][j] = 1.
 *
 * The complete method alternates (26)-(32) and (37)-(38) on one objective,
 *     f(E, lambda) = sum_i || (I - E E^T) Q_i ||_F^2 = sum_i min_{A_i} || Q_i - E A_i ||_F^2,
 * Q_i (n x 3) an orthonormal basis of the depth-weighted rows Lambda_i D_i of
 * image i and E (n x 4) orthonormal: its minimiser over E is the four leading
 * eigenvectors of T = (1/m) sum_i Q_i Q_i^T. With missing entries the rows of
 * image i exist only for its visible set V_i; the same objective restricted
 * to them is
 *     f_V(E, A, lambda) = sum_i || Q_i - S_i E A_i ||_F^2                      (V1)
 * with S_i the rows V_i and Q_i now |V_i| x 3 (the basis of the visible
 * rows). It is invariant to E -> E R, A_i -> R^-1 A_i, so E may be kept
 * orthonormal; every term is scale-free in lambda_i as before. For fixed
 * E the best A_i is the least-squares fit
 *     A_i = (E_i^T E_i)^-1 E_i^T Q_i,  E_i = S_i E                          (V2)
 * and for fixed A the rows e_j of E decouple over the points:
 *     e_j = (sum_{i: j in V_i} A_i A_i^T)^-1 sum_{i: j in V_i} A_i q_ij       (V3)
 * (q_ij the row of Q_i for point j), so (V2)-(V3) are alternating least
 * squares, each sweep lowering f_V; with every entry visible a sweep is one
 * step of subspace iteration on T and its fixed point is the four leading
 * eigenvectors, the paper's step 4. The depth update of image i keeps (38)
 * on its visible rows: lambda_i (|V_i|, unit norm) minimises
 *     sum_k || (I - F_i F_i^T) diag(lambda_i) b_k ||^2                          (V4)
 * with b_k the unit-depth basis of the visible rows and F_i an orthonormal
 * basis of S_i E, i.e. the same eigenproblem of size |V_i| (proj_depth.c).
 * The balanced gauge rescales each image to unit norm over V_i and each
 * point to unit rms over the images that see it. Cameras: P_i = the
 * least-squares fit of lambda_ij (u_ij, 1) ~ P_i e_j over V_i; sigma-hat (41)
 * with d = 2 n_obs - 3 n - 11 m + 15 (n_obs the visible entries counted).
 * The start is the affine one (depths 1) with E from the leading subspace of
 * the stack of the Q_i with zero rows where unobserved.
 *
 * Rule for which tracks count: a track seen in at least 2 images; the others
 * are left out (their X column and depths are 0). Every image must see at
 * least 6 counted tracks. */
#include "projective/proj.h"
#include "core/linalg.h"
#include <limits.h>
#include <stddef.h>
#include <math.h>
#include <string.h>

/* ALS sweeps (V2)-(V3) per outer iteration, warm-started from the last E */
#define VISIBLE_SWEEPS 3

typedef struct visible_layout {
    int *img_start;   /* m + 1 offsets into rows */
    int *img_point;   /* n_obs: the counted tracks of each image, ascending */
    int *pt_start;    /* n + 1 offsets into pt_row */
    int *pt_row;      /* n_obs: for each point, the row index (into Q) of each observation */
    int *pt_image;    /* n_obs: ... and its image */
    double *uv;       /* 2 n_obs gathered pixels */
    double *Bu;       /* 3 n_obs: unit-depth bases (the depth update's b_k) */
    double *Q;        /* 3 n_obs: depth-weighted bases */
    double *lam;      /* n_obs depths (compact) */
    double *lam_new;
    double *E;        /* n x 4 */
    double *A;        /* m x 12: A_i column-major 4 x 3 */
    double *Fi;       /* n x 4: orthonormal basis of S_i E */
    double *Wt;       /* n x 3m: the stack for the start */
    double *mu;       /* m */
    double *hist;
    double *Pw;       /* m x 12 */
    sf_proj_depth_scratch ds;
    sf_proj_gram gram;
} visible_layout;

static subsfm_status visible_layout_compute(sf_arena *a, visible_layout *L, int m, int n,
                                            const subsfm_proj_options *o)
{
    size_t mn = sf_size_mul((size_t)m, (size_t)n, &a->overflow);
    L->img_start = sf_arena_ints(a, (size_t)m + 1);
    L->img_point = sf_arena_ints(a, mn);
    L->pt_start = sf_arena_ints(a, (size_t)n + 1);
    L->pt_row = sf_arena_ints(a, mn);
    L->pt_image = sf_arena_ints(a, mn);
    L->uv = sf_arena_doubles(a, sf_size_mul(mn, 2, &a->overflow));
    L->Bu = sf_arena_doubles(a, sf_size_mul(mn, 3, &a->overflow));
    L->Q = sf_arena_doubles(a, sf_size_mul(mn, 3, &a->overflow));
    L->lam = sf_arena_doubles(a, mn);
    L->lam_new = sf_arena_doubles(a, mn);
    L->E = sf_arena_doubles(a, (size_t)n * 4);
    L->A = sf_arena_doubles(a, (size_t)m * 12);
    L->Fi = sf_arena_doubles(a, (size_t)n * 4);
    L->Wt = sf_arena_doubles(a, sf_size_mul(mn, 3, &a->overflow));
    L->mu = sf_arena_doubles(a, (size_t)m);
    L->hist = sf_arena_doubles(a, (size_t)o->max_iterations);
    L->Pw = sf_arena_doubles(a, (size_t)m * 12);
    sf_proj_depth_layout(a, &L->ds, n);
    return sf_proj_gram_layout(a, &L->gram, n, 3 * m);
}

/* Options the masked form accepts: those of subsfm_proj_solve() with the
 * balanced or relative gauge, primal form, no robust mode (it has none: the
 * flag is refused rather than ignored; acceleration is ignored). */
static subsfm_status read_visible_options(subsfm_proj_options *o, const subsfm_proj_options *in)
{
    subsfm_proj_options_init(o);
    if (in == NULL) return SUBSFM_OK;
    if (in->struct_size != sizeof(*in)) return SUBSFM_ERR_BAD_STRUCT_SIZE;
    *o = *in;
    if (o->max_iterations < 1 || !(o->tolerance > 0.0 && o->tolerance < 1.0) ||
        (o->depths != SUBSFM_PROJ_DEPTHS_BALANCED && o->depths != SUBSFM_PROJ_DEPTHS_RELATIVE) ||
        o->dual != 0 || o->robust != 0 || o->acceleration < 0 || o->acceleration > SUBSFM_PROJ_ACCEL_MAX_DEPTH)
        return SUBSFM_ERR_BAD_OPTION;
    return SUBSFM_OK;
}

static subsfm_status visible_sizes_ok(int m, int n)
{
    if (m < 2 || n < 6) return SUBSFM_ERR_BAD_SIZE;
    if ((double)n * 12.0 > (double)INT_MAX || 3.0 * m > (double)INT_MAX / 2 ||
        (double)m * n * 3.0 > (double)INT_MAX || !sf_proj_gram_size_ok(n, 3 * m))
        return SUBSFM_ERR_BAD_SIZE;
    return SUBSFM_OK;
}

subsfm_status subsfm_proj_visible_workspace_size(size_t *bytes, int m, int n, const subsfm_proj_options *opts)
{
    subsfm_proj_options o;
    visible_layout L;
    sf_arena a;
    subsfm_status st;
    if (bytes == NULL) return SUBSFM_ERR_NULL_POINTER;
    if ((st = read_visible_options(&o, opts)) != SUBSFM_OK) return st;
    if ((st = visible_sizes_ok(m, n)) != SUBSFM_OK) return st;
    sf_arena_measure(&a);
    if ((st = visible_layout_compute(&a, &L, m, n, &o)) != SUBSFM_OK) return st;
    if (sf_arena_total(&a) == SIZE_MAX) return SUBSFM_ERR_SIZE_OVERFLOW;
    *bytes = sf_arena_total(&a);
    return SUBSFM_OK;
}

/* The counted tracks (seen in >= 2 images) and both index lists; the mask's
 * entries must be 0 or 1 and the counted entries finite. */
static subsfm_status index_observations(const visible_layout *L, const unsigned char *vis, const double *u,
                                        int m, int n, int *n_obs, int *n_used)
{
    int i, j, r = 0, used = 0;
    int *count = L->pt_start; /* views per point, then offsets */
    for (j = 0; j <= n; ++j) count[j] = 0;
    for (i = 0; i < m; ++i)
        for (j = 0; j < n; ++j) {
            unsigned char v = vis[(size_t)i * n + j];
            if (v > 1) return SUBSFM_ERR_BAD_OPTION;
            count[j] += v;
        }
    for (i = 0; i < m; ++i) {
        L->img_start[i] = r;
        for (j = 0; j < n; ++j) {
            const double *uij = u + ((size_t)i * n + j) * 2;
            if (!vis[(size_t)i * n + j] || count[j] < 2) continue;
            if (!isfinite(uij[0]) || !isfinite(uij[1])) return SUBSFM_ERR_NONFINITE;
            L->img_point[r] = j;
            L->uv[2 * r] = uij[0];
            L->uv[2 * r + 1] = uij[1];
            ++r;
        }
        if (r - L->img_start[i] < 6) return SUBSFM_ERR_DEGENERATE;
    }
    L->img_start[m] = r;
    for (j = 0; j < n; ++j) used += count[j] >= 2;
    /* point lists: offsets from the counts, then fill image by image */
    {
        int acc = 0, c;
        for (j = 0; j < n; ++j) {
            c = count[j] >= 2 ? count[j] : 0;
            count[j] = acc;
            acc += c;
        }
        count[n] = acc;
        for (i = 0; i < m; ++i)
            for (r = L->img_start[i]; r < L->img_start[i + 1]; ++r) {
                int p = L->img_point[r], slot = count[p]++;
                L->pt_row[slot] = r;
                L->pt_image[slot] = i;
            }
        for (j = n; j > 0; --j) count[j] = count[j - 1];
        count[0] = 0;
    }
    *n_obs = L->img_start[m];
    *n_used = used;
    return SUBSFM_OK;
}

/* Bases of every image's visible rows with the depths lam (NULL: 1) into Q. */
static subsfm_status visible_bases(double *Q, const visible_layout *L, const double *lam, int m)
{
    int i;
    for (i = 0; i < m; ++i) {
        int r0 = L->img_start[i], ni = L->img_start[i + 1] - r0;
        subsfm_status st = sf_proj_image_basis(Q + (size_t)3 * r0, L->uv + (size_t)2 * r0,
                                               lam ? lam + r0 : NULL, ni);
        if (st != SUBSFM_OK) return st;
    }
    return SUBSFM_OK;
}

/* G = E_i^T E_i (4 x 4, lower) and R = E_i^T Q_i (4 x 3) for image i. */
static void image_normal_equations(double G[16], double R[12], const visible_layout *L, int i, int n)
{
    int r, a, b, k;
    memset(G, 0, sizeof(double) * 16);
    memset(R, 0, sizeof(double) * 12);
    for (r = L->img_start[i]; r < L->img_start[i + 1]; ++r) {
        int j = L->img_point[r], ni = L->img_start[i + 1] - L->img_start[i];
        const double *q = L->Q + (size_t)3 * L->img_start[i];
        int row = r - L->img_start[i];
        double e[4];
        for (a = 0; a < 4; ++a) e[a] = L->E[(size_t)a * n + j];
        for (a = 0; a < 4; ++a) {
            for (b = a; b < 4; ++b) G[a * 4 + b] += e[a] * e[b];
            for (k = 0; k < 3; ++k) R[k * 4 + a] += e[a] * q[(size_t)k * ni + row];
        }
    }
}

/* (V2) for every image; returns the objective (V1) sum_i (3 - |L^-1 R|^2). */
static subsfm_status fit_cameras_of_bases(double *f, const visible_layout *L, int m, int n)
{
    int i, k, a;
    double total = 0.0;
    for (i = 0; i < m; ++i) {
        double G[16], R[12];
        image_normal_equations(G, R, L, i, n);
        if (sf_cholesky(4, G, 4) != SUBSFM_OK) return SUBSFM_ERR_DEGENERATE;
        memcpy(L->A + (size_t)12 * i, R, sizeof R);
        if (sf_cholesky_solve(4, 3, G, 4, L->A + (size_t)12 * i, 4) != SUBSFM_OK) return SUBSFM_ERR_DEGENERATE;
        /* |P_{E_i} Q_i|^2 = tr(R^T G^-1 R) = sum of R . A */
        for (k = 0; k < 3; ++k)
            for (a = 0; a < 4; ++a) total -= R[k * 4 + a] * L->A[(size_t)12 * i + k * 4 + a];
        total += 3.0;
    }
    *f = total;
    return SUBSFM_OK;
}

/* (V3) for every counted point; unused points keep e_j = 0. */
static subsfm_status fit_points(const visible_layout *L, int m, int n)
{
    int j, s, a, b, k;
    (void)m;
    for (j = 0; j < n; ++j) {
        double H[16] = { 0.0 }, g[4] = { 0.0 };
        if (L->pt_start[j + 1] == L->pt_start[j]) {
            for (a = 0; a < 4; ++a) L->E[(size_t)a * n + j] = 0.0;
            continue;
        }
        for (s = L->pt_start[j]; s < L->pt_start[j + 1]; ++s) {
            int i = L->pt_image[s], r = L->pt_row[s], r0 = L->img_start[i], ni = L->img_start[i + 1] - r0;
            const double *Ai = L->A + (size_t)12 * i, *q = L->Q + (size_t)3 * r0;
            for (k = 0; k < 3; ++k) {
                double qk = q[(size_t)k * ni + (r - r0)];
                for (a = 0; a < 4; ++a) {
                    g[a] += Ai[k * 4 + a] * qk;
                    for (b = a; b < 4; ++b) H[a * 4 + b] += Ai[k * 4 + a] * Ai[k * 4 + b];
                }
            }
        }
        if (sf_cholesky(4, H, 4) != SUBSFM_OK || sf_cholesky_solve(4, 1, H, 4, g, 4) != SUBSFM_OK)
            return SUBSFM_ERR_DEGENERATE;
        for (a = 0; a < 4; ++a) L->E[(size_t)a * n + j] = g[a];
    }
    return SUBSFM_OK;
}

/* E <- E L^-T for E^T E = L L^T (orthonormal columns, same span). */
static subsfm_status orthonormalise_columns(double *E, int rows, int ld)
{
    double G[16] = { 0.0 };
    int a, b, j;
    for (a = 0; a < 4; ++a)
        for (b = a; b < 4; ++b) G[a * 4 + b] = sf_dot(E + (size_t)a * ld, E + (size_t)b * ld, (size_t)rows);
    if (sf_cholesky(4, G, 4) != SUBSFM_OK) return SUBSFM_ERR_DEGENERATE;
    for (j = 0; j < rows; ++j) {
        double x[4];
        for (a = 0; a < 4; ++a) {
            double v = E[(size_t)a * ld + j];
            for (b = 0; b < a; ++b) v -= G[b * 4 + a] * x[b];
            x[a] = v / G[a * 4 + a];
        }
        for (a = 0; a < 4; ++a) E[(size_t)a * ld + j] = x[a];
    }
    return SUBSFM_OK;
}

/* The start of E: the leading subspace of the stack of the Q_i with zero rows
 * where unobserved (the complete method's step 4 on zero-filled data). */
static subsfm_status start_subspace(const visible_layout *L, int m, int n)
{
    int i, r, k;
    double g4, g5;
    memset(L->Wt, 0, sizeof(double) * (size_t)n * 3 * m);
    for (i = 0; i < m; ++i) {
        int r0 = L->img_start[i], ni = L->img_start[i + 1] - r0;
        for (r = 0; r < ni; ++r)
            for (k = 0; k < 3; ++k)
                L->Wt[((size_t)3 * i + k) * n + L->img_point[r0 + r]] = L->Q[(size_t)3 * r0 + (size_t)k * ni + r];
    }
    return sf_proj_leading_subspace(L->E, &g4, &g5, L->Wt, n, 3 * m, &L->gram);
}

/* Steps 2-4: the bases with the current depths, then ALS sweeps from the
 * current E (kept orthonormal); *f the objective (V1) after the last. */
static subsfm_status reconstruct_visible(const visible_layout *L, int m, int n, int sweeps, double *f)
{
    int s;
    subsfm_status st = visible_bases(L->Q, L, L->lam, m);
    if (st != SUBSFM_OK) return st;
    for (s = 0; s < sweeps; ++s) {
        if ((st = fit_cameras_of_bases(f, L, m, n)) != SUBSFM_OK) return st;
        if ((st = fit_points(L, m, n)) != SUBSFM_OK) return st;
        if ((st = orthonormalise_columns(L->E, n, n)) != SUBSFM_OK) return st;
    }
    return fit_cameras_of_bases(f, L, m, n);
}

/* Step 6 on the visible rows of every image (V4). */
static subsfm_status update_depths_visible(const visible_layout *L, int m, int n)
{
    int i, r, a;
    for (i = 0; i < m; ++i) {
        int r0 = L->img_start[i], ni = L->img_start[i + 1] - r0;
        subsfm_status st;
        for (a = 0; a < 4; ++a)
            for (r = 0; r < ni; ++r) L->Fi[(size_t)a * ni + r] = L->E[(size_t)a * n + L->img_point[r0 + r]];
        if ((st = orthonormalise_columns(L->Fi, ni, ni)) != SUBSFM_OK) return st;
        st = sf_proj_depth_update_warm(L->lam_new + r0, L->mu + i, L->lam + r0, L->Bu + (size_t)3 * r0, L->Fi,
                                       ni, &L->ds);
        if (st != SUBSFM_OK) return st;
    }
    return SUBSFM_OK;
}

/* The balanced gauge on the compact depths: each image unit norm over its
 * rows, then each point unit rms over the images that see it. */
static subsfm_status gauge_visible(double *lam, const visible_layout *L, int m, int n, int depths)
{
    int i, j, r, s;
    if (depths == SUBSFM_PROJ_DEPTHS_RELATIVE) return SUBSFM_OK;
    for (i = 0; i < m; ++i) {
        double ss = 0.0;
        for (r = L->img_start[i]; r < L->img_start[i + 1]; ++r) ss += lam[r] * lam[r];
        if (!(ss > 0.0) || !isfinite(ss)) return SUBSFM_ERR_NO_CONVERGENCE;
        ss = 1.0 / sqrt(ss);
        for (r = L->img_start[i]; r < L->img_start[i + 1]; ++r) lam[r] *= ss;
    }
    for (j = 0; j < n; ++j) {
        int c = L->pt_start[j + 1] - L->pt_start[j];
        double ss = 0.0;
        if (c == 0) continue;
        for (s = L->pt_start[j]; s < L->pt_start[j + 1]; ++s) ss += lam[L->pt_row[s]] * lam[L->pt_row[s]];
        ss = sqrt(ss / c);
        if (!(ss > 1e-300) || !isfinite(ss)) return SUBSFM_ERR_NO_CONVERGENCE;
        for (s = L->pt_start[j]; s < L->pt_start[j + 1]; ++s) lam[L->pt_row[s]] /= ss;
    }
    return SUBSFM_OK;
}

/* Cameras by least squares over the visible rows (section 5.1) and the sum
 * of squared back-projection errors. */
static subsfm_status cameras_visible(double *sse, const visible_layout *L, int m, int n)
{
    int i, r, a, b, c;
    double total = 0.0;
    for (i = 0; i < m; ++i) {
        double G[16] = { 0.0 }, R[12] = { 0.0 }, *Pi = L->Pw + (size_t)12 * i;
        for (r = L->img_start[i]; r < L->img_start[i + 1]; ++r) {
            int j = L->img_point[r];
            double e[4], y[3];
            for (a = 0; a < 4; ++a) e[a] = L->E[(size_t)a * n + j];
            y[0] = L->lam[r] * L->uv[2 * r], y[1] = L->lam[r] * L->uv[2 * r + 1], y[2] = L->lam[r];
            for (a = 0; a < 4; ++a) {
                for (b = a; b < 4; ++b) G[a * 4 + b] += e[a] * e[b];
                for (c = 0; c < 3; ++c) R[c * 4 + a] += e[a] * y[c];
            }
        }
        if (sf_cholesky(4, G, 4) != SUBSFM_OK || sf_cholesky_solve(4, 3, G, 4, R, 4) != SUBSFM_OK)
            return SUBSFM_ERR_DEGENERATE;
        /* P_i row c = (G^-1 R column c)^T */
        for (c = 0; c < 3; ++c)
            for (a = 0; a < 4; ++a) Pi[c * 4 + a] = R[c * 4 + a];
        for (r = L->img_start[i]; r < L->img_start[i + 1]; ++r) {
            int j = L->img_point[r];
            double x[3], du, dv;
            for (c = 0; c < 3; ++c) {
                x[c] = 0.0;
                for (a = 0; a < 4; ++a) x[c] += Pi[c * 4 + a] * L->E[(size_t)a * n + j];
            }
            if (!(fabs(x[2]) > 0.0)) return SUBSFM_ERR_NO_CONVERGENCE;
            du = x[0] / x[2] - L->uv[2 * r];
            dv = x[1] / x[2] - L->uv[2 * r + 1];
            total += du * du + dv * dv;
        }
    }
    if (!isfinite(total)) return SUBSFM_ERR_NO_CONVERGENCE;
    *sse = total;
    return SUBSFM_OK;
}

/* The outer iteration; info fields filled, L->lam the final depths. */
static subsfm_status iterate_visible(const visible_layout *L, subsfm_proj_info *res, int m, int n, int n_obs,
                                     const subsfm_proj_options *o)
{
    int i, it;
    double f = 0.0, change = INFINITY;
    subsfm_status st;
    for (i = 0; i < n_obs; ++i) L->lam[i] = 1.0;
    for (i = 0; i < m; ++i) L->mu[i] = 0.0;
    if ((st = gauge_visible(L->lam, L, m, n, o->depths)) != SUBSFM_OK) return st;
    if ((st = visible_bases(L->Q, L, L->lam, m)) != SUBSFM_OK) return st;
    if ((st = start_subspace(L, m, n)) != SUBSFM_OK) return st;
    for (it = 0; it < o->max_iterations; ++it) {
        if ((st = reconstruct_visible(L, m, n, VISIBLE_SWEEPS, &f)) != SUBSFM_OK) return st;
        L->hist[it] = f > 0.0 ? f / m : 0.0;
        if ((st = update_depths_visible(L, m, n)) != SUBSFM_OK) return st;
        if ((st = gauge_visible(L->lam_new, L, m, n, o->depths)) != SUBSFM_OK) return st;
        change = sf_proj_relative_change(L->lam_new, L->lam, (size_t)n_obs);
        memcpy(L->lam, L->lam_new, sizeof(double) * (size_t)n_obs);
        res->iterations = it + 1;
        if (change < o->tolerance) { res->converged = 1; break; }
    }
    /* the reconstruction of the final depths */
    if ((st = reconstruct_visible(L, m, n, VISIBLE_SWEEPS, &f)) != SUBSFM_OK) return st;
    res->proximity = f > 0.0 ? f / m : 0.0; /* rounding can take it below 0 */
    res->depth_change = change;
    return SUBSFM_OK;
}

subsfm_status subsfm_proj_solve_visible(double *P, double *X, double *depths, double *history,
                                        subsfm_proj_info *info, const double *u, const unsigned char *visible,
                                        int m, int n, const subsfm_proj_options *opts, void *work,
                                        size_t work_size)
{
    subsfm_proj_options o;
    visible_layout L;
    sf_arena a;
    subsfm_proj_info res;
    subsfm_status st;
    size_t need;
    int n_obs = 0, n_used = 0, i, r, c;
    double sse = 0.0, d;
    if (u == NULL || visible == NULL || info == NULL) return SUBSFM_ERR_NULL_POINTER;
    if (info->struct_size != sizeof(subsfm_proj_info) && info->struct_size != offsetof(subsfm_proj_info, inliers))
        return SUBSFM_ERR_BAD_STRUCT_SIZE;
    if ((st = subsfm_proj_visible_workspace_size(&need, m, n, opts)) != SUBSFM_OK) return st;
    read_visible_options(&o, opts);
    if ((st = sf_workspace_check(work, work_size, need)) != SUBSFM_OK) return st;
    sf_arena_init(&a, work, work_size);
    if ((st = visible_layout_compute(&a, &L, m, n, &o)) != SUBSFM_OK) return st;
    if (a.exhausted || a.overflow) return SUBSFM_ERR_INTERNAL;
    if ((st = index_observations(&L, visible, u, m, n, &n_obs, &n_used)) != SUBSFM_OK) return st;
    d = 2.0 * n_obs - 3.0 * n_used - 11.0 * m + 15.0;
    if (!(d > 0.0)) return SUBSFM_ERR_BAD_SIZE;
    if ((st = visible_bases(L.Bu, &L, NULL, m)) != SUBSFM_OK) return st;
    memset(&res, 0, sizeof res);
    if ((st = iterate_visible(&L, &res, m, n, n_obs, &o)) != SUBSFM_OK) return st;
    if ((st = cameras_visible(&sse, &L, m, n)) != SUBSFM_OK) return st;
    res.struct_size = sizeof res;
    res.sigma4 = 0.0;
    res.proximity_ratio = 0.0;
    res.sigma_hat = sqrt(sse / d);
    if (P) memcpy(P, L.Pw, sizeof(double) * (size_t)m * 12);
    if (X) memcpy(X, L.E, sizeof(double) * (size_t)n * 4);
    if (depths) {
        memset(depths, 0, sizeof(double) * (size_t)m * n);
        for (i = 0; i < m; ++i)
            for (r = L.img_start[i]; r < L.img_start[i + 1]; ++r) depths[(size_t)i * n + L.img_point[r]] = L.lam[r];
    }
    if (history) memcpy(history, L.hist, sizeof(double) * (size_t)res.iterations);
    res.inliers = n_used;
    c = (int)(sizeof(size_t));
    memcpy((unsigned char *)info + c, (const unsigned char *)&res + c, info->struct_size - (size_t)c);
    return res.converged ? SUBSFM_OK : SUBSFM_NOT_CONVERGED;
}
