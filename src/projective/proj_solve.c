/* proj_solve.c - batch iterative projective factorization (paper 001,
 * sections 3-4): primal form through the thin SVD of the stacked image bases,
 * dual affine-shape form (34)-(35), (40) through n x n eigenproblems. */
#include "projective/proj.h"
#include "core/linalg.h"
#include <limits.h>
#include <stddef.h>
#include <math.h>
#include <string.h>

void subsfm_proj_options_init(subsfm_proj_options *opts)
{
    if (opts == NULL) return;
    opts->struct_size = sizeof(*opts);
    opts->max_iterations = 200;
    opts->tolerance = 1e-10;
    opts->depths = SUBSFM_PROJ_DEPTHS_BALANCED;
    opts->dual = 0;
    opts->acceleration = SUBSFM_PROJ_ACCEL_DEFAULT;
    opts->robust = 0;
    opts->robust_seed = 0;
    opts->robust_threshold = 3.0;
    opts->robust_subsets = 100;
    opts->inlier_mask = NULL;
}

/* sizeof(subsfm_proj_options) before the `acceleration` field was appended
 * (version 1) and before the robust fields (version 2) */
#define PROJ_OPTIONS_V1_SIZE offsetof(subsfm_proj_options, acceleration)
#define PROJ_OPTIONS_V2_SIZE offsetof(subsfm_proj_options, robust)
/* sizeof(subsfm_proj_info) before `inliers` was appended */
#define PROJ_INFO_V1_SIZE offsetof(subsfm_proj_info, inliers)

/* Options with defaults for the fields a shorter (older) struct lacks. */
static subsfm_status read_options(subsfm_proj_options *o, const subsfm_proj_options *in)
{
    subsfm_proj_options defaults;
    subsfm_status st;
    subsfm_proj_options_init(&defaults);
    *o = defaults;
    if (in == NULL) return SUBSFM_OK;
    /* the known layouts: before `acceleration` (version 1) and the current one */
    if (in->struct_size != PROJ_OPTIONS_V1_SIZE && in->struct_size != PROJ_OPTIONS_V2_SIZE &&
        in->struct_size != sizeof(*in))
        return SUBSFM_ERR_BAD_STRUCT_SIZE;
    st = sf_options_adopt(o, &defaults, sizeof defaults, in, PROJ_OPTIONS_V1_SIZE);
    if (st != SUBSFM_OK) return st;
    if (o->max_iterations < 1 || !(o->tolerance > 0.0 && o->tolerance < 1.0) ||
        o->depths < SUBSFM_PROJ_DEPTHS_BALANCED || o->depths > SUBSFM_PROJ_DEPTHS_KINETIC ||
        (o->dual != 0 && o->dual != 1) || o->acceleration < 0 ||
        o->acceleration > SUBSFM_PROJ_ACCEL_MAX_DEPTH || (o->robust != 0 && o->robust != 1) ||
        !(o->robust_threshold >= 1.0 && o->robust_threshold <= 100.0) || o->robust_subsets < 1 ||
        o->robust_subsets > SUBSFM_PROJ_ROBUST_MAX_SUBSETS || (o->robust && o->dual))
        return SUBSFM_ERR_BAD_OPTION;
    return SUBSFM_OK;
}

/* Depth of the Anderson acceleration the options ask for (0: plain iteration). */
static int acceleration_depth(const subsfm_proj_options *o)
{
    return o->depths == SUBSFM_PROJ_DEPTHS_RELATIVE ? 0 : o->acceleration;
}

static subsfm_status check_sizes(int m, int n, const subsfm_proj_options *o)
{
    double d = 2.0 * m * n - 3.0 * n - 11.0 * m + 15.0;
    if (m < 2 || n < 6 || !(d > 0.0)) return SUBSFM_ERR_BAD_SIZE;
    /* LAPACK takes int dimensions: the n x 3m stack must be addressable, and
     * so must the mn x depth least-squares problem of the acceleration */
    if ((double)n * 12.0 > (double)INT_MAX || 3.0 * m > (double)INT_MAX / 2) return SUBSFM_ERR_BAD_SIZE;
    /* and the Gram matrix of the stack's smaller side, min(n, 3m)^2 entries */
    if (!sf_proj_gram_size_ok(n, 3 * m)) return SUBSFM_ERR_BAD_SIZE;
    if (acceleration_depth(o) > 0 && (double)m * n > (double)INT_MAX) return SUBSFM_ERR_BAD_SIZE;
    if (o->dual && n > SUBSFM_PROJ_DUAL_MAX_POINTS) return SUBSFM_ERR_BAD_SIZE;
    return SUBSFM_OK;
}

typedef struct solve_layout {
    double *B;        /* m blocks of n x 3: orthonormal bases of the image rows */
    double *lam;      /* lam[m][n] current depths */
    double *lam_new;  /* lam[m][n] next depths */
    double *Wt;       /* n x 3m: bases of Lambda_i D_i (W^T) */
    sf_proj_gram gram; /* primal: the leading subspace of the stack */
    double *mu;       /* m: smallest eigenvalue of each image's last depth update */
    double *E;        /* n x 4: reconstruction X^T */
    double *hist;     /* max_iterations proximities */
    double *Pw;       /* m x 12 cameras */
    int *idx;         /* n: duplicate check */
    double *lwork_buf; size_t lwork; /* SVD (primal) or dsyev n (dual) */
    sf_proj_depth_scratch ds;
    double *Mm, *Cd, *Ad, *ev; /* dual: n x n M and eigenvectors, S S^T, (40) matrix; n eigenvalues */
    /* Anderson acceleration (depth > 0, core/anderson.c): the last depth + 1
     * pairs (f, G) of mn depths, and the iterate of the newest pair */
    int depth;
    sf_anderson an;
    double *x_prev;
    /* the block iteration: a block from an earlier reconstruction is held
     * (warm_ready), the last reconstruction used it (warm) */
    int warm_ready, warm;
} solve_layout;

/* The block iteration's subspace within this multiple of the depth
 * tolerance of the leading subspace: the depths then move by well under
 * the stopping rule's threshold from the exact reconstruction's (the depth
 * update (38) is Lipschitz in E with a constant of order 1 on these scenes,
 * so the fixed point and every printed digit stay). */
#define SUBSPACE_TOL 1e-3

static subsfm_status solve_layout_compute(sf_arena *a, solve_layout *L, int m, int n,
                                          const subsfm_proj_options *o)
{
    size_t mn = sf_size_mul((size_t)m, (size_t)n, &a->overflow); /* can exceed a 32-bit size_t */
    subsfm_status st;
    L->B = sf_arena_doubles(a, sf_size_mul(mn, 3, &a->overflow));
    L->lam = sf_arena_doubles(a, mn);
    L->lam_new = sf_arena_doubles(a, mn);
    L->Wt = sf_arena_doubles(a, sf_size_mul(mn, 3, &a->overflow));
    L->E = sf_arena_doubles(a, (size_t)n * 4);
    L->hist = sf_arena_doubles(a, (size_t)o->max_iterations);
    L->Pw = sf_arena_doubles(a, (size_t)m * 12);
    L->idx = sf_arena_ints(a, (size_t)n);
    sf_proj_depth_layout(a, &L->ds, n);
    L->mu = sf_arena_doubles(a, (size_t)m);
    if (!o->dual) {
        st = sf_proj_gram_layout(a, &L->gram, n, 3 * m);
        sf_proj_gram_layout_block(a, &L->gram, n, 3 * m);
        L->lwork = 1;
        L->Mm = L->Cd = L->Ad = L->ev = NULL;
    } else {
        size_t nn = (size_t)n * n;
        memset(&L->gram, 0, sizeof L->gram);
        L->Mm = sf_arena_doubles(a, nn);
        L->Cd = sf_arena_doubles(a, nn);
        L->Ad = sf_arena_doubles(a, nn);
        L->ev = sf_arena_doubles(a, (size_t)n);
        st = sf_sym_eig_lwork('V', n, &L->lwork);
    }
    if (st != SUBSFM_OK) return st;
    L->lwork_buf = sf_arena_doubles(a, L->lwork);
    L->depth = acceleration_depth(o);
    L->x_prev = NULL;
    L->warm_ready = L->warm = 0;
    memset(&L->an, 0, sizeof L->an);
    if (L->depth > 0) {
        /* m n >= 2 n >= 12 > depth: the least-squares problem is
         * overdetermined, and check_sizes() kept m n within int */
        if ((st = sf_anderson_layout(a, &L->an, L->depth, mn, SF_ANDERSON_NORMAL)) != SUBSFM_OK) return st;
        L->x_prev = sf_arena_doubles(a, mn);
    }
    return SUBSFM_OK;
}

subsfm_status subsfm_proj_workspace_size(size_t *bytes, int m, int n, const subsfm_proj_options *opts)
{
    subsfm_proj_options o;
    solve_layout L;
    sf_arena a;
    subsfm_status st;
    if (bytes == NULL) return SUBSFM_ERR_NULL_POINTER;
    if ((st = read_options(&o, opts)) != SUBSFM_OK) return st;
    if ((st = check_sizes(m, n, &o)) != SUBSFM_OK) return st;
    sf_arena_measure(&a);
    if ((st = solve_layout_compute(&a, &L, m, n, &o)) != SUBSFM_OK) return st;
    if (sf_arena_total(&a) == SIZE_MAX) return SUBSFM_ERR_SIZE_OVERFLOW;
    *bytes = sf_arena_total(&a);
    if (o.robust) {
        size_t extra = sf_proj_robust_extra_bytes(m, n, &o);
        if (extra == SIZE_MAX || *bytes > SIZE_MAX - extra) return SUBSFM_ERR_SIZE_OVERFLOW;
        *bytes += extra;
    }
    return SUBSFM_OK;
}

subsfm_status sf_proj_dense_workspace_size(size_t *bytes, int m, int n, const subsfm_proj_options *o)
{
    solve_layout L;
    sf_arena a;
    subsfm_status st;
    if ((st = check_sizes(m, n, o)) != SUBSFM_OK) return st;
    sf_arena_measure(&a);
    if ((st = solve_layout_compute(&a, &L, m, n, o)) != SUBSFM_OK) return st;
    if (sf_arena_total(&a) == SIZE_MAX) return SUBSFM_ERR_SIZE_OVERFLOW;
    *bytes = sf_arena_total(&a);
    return SUBSFM_OK;
}

/* Stack of orthonormal bases of Lambda_i D_i (the Remark after Prop. 4.1), as
 * the columns of Wt (n x 3m). */
static subsfm_status stack_depth_weighted_bases(double *Wt, const double *u, const double *lam,
                                                int m, int n)
{
    int i;
    for (i = 0; i < m; ++i) {
        subsfm_status st = sf_proj_image_basis(Wt + (size_t)i * 3 * n, u + (size_t)i * n * 2,
                                               lam + (size_t)i * n, n);
        if (st != SUBSFM_OK) return st;
    }
    return SUBSFM_OK;
}

/* Primal reconstruction (26)-(32): T = W^T W / m, so sigma_k(T) = s_k(W)^2 / m
 * and the eigenvectors of T are the left singular vectors of W^T (n x 3m).
 * Only four of them and sigma_5 are used, so no SVD: the eigenvectors of the
 * Gram matrix of the smaller side (proj_gram.c), or, for large stacks once
 * a previous iteration's block exists, the warm-started block iteration
 * (proj_subspace.c), whose subspace is certified within SUBSPACE_TOL times
 * the depth tolerance of the leading one. L->warm says which ran: its
 * sigma_5 is the fifth Ritz value (a lower bound), made exact by
 * exact_proximity() where the solve reports it. */
static subsfm_status reconstruct_primal(solve_layout *L, const double *u, int m, int n, double tol,
                                        double *sig4, double *sig5)
{
    subsfm_status st;
    L->warm = 0;
    if ((st = stack_depth_weighted_bases(L->Wt, u, L->lam, m, n)) != SUBSFM_OK) return st;
    L->warm = L->warm_ready &&
              sf_proj_leading_subspace_warm(L->E, sig4, sig5, L->Wt, n, 3 * m, SUBSPACE_TOL * tol, &L->gram);
    if (!L->warm) {
        if ((st = sf_proj_leading_subspace(L->E, sig4, sig5, L->Wt, n, 3 * m, &L->gram)) != SUBSFM_OK) return st;
        L->warm_ready = L->gram.Q != NULL;
    }
    *sig4 /= m;
    *sig5 /= m;
    return SUBSFM_OK;
}

/* sigma_5 of the last reconstruction at full accuracy when the block
 * iteration gave it (Wt, still the stack of that reconstruction, is
 * overwritten). */
static subsfm_status exact_proximity(solve_layout *L, int m, int n, double *sig5)
{
    double gamma5;
    subsfm_status st;
    if (!L->warm) return SUBSFM_OK;
    if ((st = sf_proj_residual_largest(&gamma5, L->Wt, L->E, n, 3 * m, &L->gram)) != SUBSFM_OK) return st;
    *sig5 = gamma5 / m;
    return SUBSFM_OK;
}

/* Dual reconstruction (34)-(35): M = (1/m) sum S_i = I - T formed explicitly
 * (n x n); its n - 4 largest eigenvectors span the shape S, the other four the
 * depth space D. pi = 1 - tau_{n-4} equals sigma_5(T). */
static subsfm_status reconstruct_dual(const solve_layout *L, const double *u, int m, int n,
                                      double *sig4, double *sig5)
{
    int j;
    subsfm_status st = stack_depth_weighted_bases(L->Wt, u, L->lam, m, n);
    if (st != SUBSFM_OK) return st;
    sf_gemm('N', 'T', n, n, 3 * m, -1.0 / m, L->Wt, n, L->Wt, n, 0.0, L->Mm, n);
    for (j = 0; j < n; ++j) L->Mm[(size_t)j * n + j] += 1.0;
    st = sf_sym_eig('V', n, L->Mm, n, L->ev, L->lwork_buf, L->lwork);
    if (st != SUBSFM_OK) return st;
    /* ascending: columns 0..3 are the smallest tau, i.e. the largest sigma */
    memcpy(L->E, L->Mm, sizeof(double) * (size_t)n * 4);
    *sig4 = 1.0 - L->ev[3];
    *sig5 = 1.0 - L->ev[4];
    /* C = S S^T from the n - 4 shape vectors */
    sf_gemm('N', 'T', n, n, n - 4, 1.0, L->Mm + (size_t)n * 4, n, L->Mm + (size_t)n * 4, n, 0.0, L->Cd, n);
    return SUBSFM_OK;
}

/* Dual depth update (40): minimise ||T_{D_i} Lambda_i S||_F^2 over ||lam|| = 1,
 * i.e. the smallest eigenvector of sum_k diag(s_k) B B^T diag(s_k) =
 * (B B^T) .* (S S^T), formed explicitly (n x n). */
static subsfm_status depth_update_dual(double *lam, const double *B, const solve_layout *L, int n)
{
    size_t k, nn = (size_t)n * n;
    int j;
    double norm = 0.0, sum = 0.0;
    subsfm_status st;
    sf_gemm('N', 'T', n, n, 3, 1.0, B, n, B, n, 0.0, L->Ad, n);
    for (k = 0; k < nn; ++k) L->Ad[k] *= L->Cd[k];
    st = sf_sym_eig('V', n, L->Ad, n, L->ev, L->lwork_buf, L->lwork);
    if (st != SUBSFM_OK) return st;
    for (j = 0; j < n; ++j) { norm += L->Ad[j] * L->Ad[j]; sum += L->Ad[j]; }
    norm = sqrt(norm);
    if (!(norm > 0.0)) return SUBSFM_ERR_NO_CONVERGENCE;
    if (sum < 0.0) norm = -norm;
    for (j = 0; j < n; ++j) lam[j] = L->Ad[j] / norm;
    return SUBSFM_OK;
}

/* Anderson acceleration (type II, Walker and Ni 2011; core/anderson.c) of
 * the depth fixed-point map lam -> G(lam) (reconstruction, depth update (38),
 * gauge): the next depths are G(x) extrapolated from the last steps' pairs
 * (x_j, G(x_j)). A fixed point of G is a fixed point of the accelerated
 * iteration, so the answer is unchanged; the stopping rule still measures
 * ||G(x) - x||. Not in the paper: the plain iteration converges linearly
 * (about 0.47 per step noise-free, slower for slowly varying sequences). */

/* Forgets every pair but the step x -> g (the reference of the next one). */
static void anderson_restart(solve_layout *L, const double *x, const double *g)
{
    sf_anderson_reset(&L->an);
    sf_anderson_push(&L->an, x, g);
}

/* Records the step x -> g (x in lam, g in lam_new) and writes the next depths
 * into lam: extrapolated, or g itself while fewer than two pairs are held or
 * the mix declines (a rank-deficient or non-finite fit, which also restarts
 * the history). Returns 1 when lam is an extrapolation; x is kept in x_prev
 * for the safeguard. */
static int anderson_step(solve_layout *L, double *lam, const double *g, size_t mn)
{
    int held;
    sf_anderson_push(&L->an, lam, g);
    memcpy(L->x_prev, lam, sizeof(double) * mn);
    held = L->an.count;
    if (sf_anderson_mix(lam, &L->an)) return 1;
    memcpy(lam, g, sizeof(double) * mn);
    if (held > 1) anderson_restart(L, L->x_prev, g);
    return 0;
}

/* Safeguard: an extrapolation is kept when its residual (the relative depth
 * change of the stopping rule) is at most this multiple of the previous
 * accepted one. Anderson's residuals are not monotone: measured on the
 * slowly varying 5 px scenes (m = 10, 50 trials), 2 instead of 1 converges in
 * 92% instead of 88% of the runs (90th percentile 69 instead of 200
 * iterations) and changes nothing in the other cells; 10 is worse again. */
#define PROJ_ACCEL_GROWTH 2.0

/* Drops extrapolated depths for the plain step G(x_prev) of the newest pair
 * and restarts the history (the previous step stays the reference). */
static void reject_extrapolation(solve_layout *L, size_t mn)
{
    memcpy(L->lam, sf_anderson_newest_g(&L->an), sizeof(double) * mn);
    anderson_restart(L, L->x_prev, L->lam);
}

static int all_images_identical(const double *u, int m, int n)
{
    size_t k, per = (size_t)n * 2;
    int i;
    for (i = 1; i < m; ++i)
        for (k = 0; k < per; ++k)
            if (u[(size_t)i * per + k] != u[k]) return 0;
    return 1;
}

static void write_info(subsfm_proj_info *info, const subsfm_proj_info *src)
{
    size_t sz = info->struct_size;
    memcpy((unsigned char *)info + sizeof(size_t), (const unsigned char *)src + sizeof(size_t),
           sz - sizeof(size_t));
}

subsfm_status subsfm_proj_solve(double *P, double *X, double *depths, double *history,
                                subsfm_proj_info *info, const double *u, int m, int n,
                                const subsfm_proj_options *opts, void *work, size_t work_size)
{
    subsfm_proj_options o;
    subsfm_proj_info res;
    subsfm_status st;
    size_t need;
    if (u == NULL || info == NULL) return SUBSFM_ERR_NULL_POINTER;
    if (info->struct_size != sizeof(subsfm_proj_info) && info->struct_size != PROJ_INFO_V1_SIZE)
        return SUBSFM_ERR_BAD_STRUCT_SIZE;
    if ((st = subsfm_proj_workspace_size(&need, m, n, opts)) != SUBSFM_OK) return st;
    read_options(&o, opts);
    if ((st = sf_workspace_check(work, work_size, need)) != SUBSFM_OK) return st;
    if (!sf_all_finite(u, (size_t)m * n * 2)) return SUBSFM_ERR_NONFINITE;
    memset(&res, 0, sizeof res);
    st = o.robust ? sf_proj_solve_robust(P, X, depths, history, &res, u, m, n, &o, work, work_size)
                  : sf_proj_solve_dense(P, X, depths, history, &res, u, m, n, &o, work, work_size);
    if (st >= 0) {
        if (!o.robust && o.inlier_mask) memset(o.inlier_mask, 1, (size_t)n);
        write_info(info, &res);
    }
    return st;
}

subsfm_status sf_proj_solve_dense(double *P, double *X, double *depths, double *history,
                                  subsfm_proj_info *out, const double *u, int m, int n,
                                  const subsfm_proj_options *opts, void *work, size_t work_size)
{
    subsfm_proj_options o = *opts;
    solve_layout L;
    sf_arena a;
    subsfm_proj_info res;
    subsfm_status st;
    size_t mn;
    int i, j, it, c;
    double sig4 = 0.0, sig5 = 0.0, sse = 0.0, change = INFINITY, accept_change = INFINITY;
    int extrapolated = 0;

    mn = (size_t)m * n;
    if (all_images_identical(u, m, n)) return SUBSFM_ERR_NO_MOTION;
    sf_arena_init(&a, work, work_size);
    if ((st = solve_layout_compute(&a, &L, m, n, &o)) != SUBSFM_OK) return st;
    if (a.exhausted || a.overflow) return SUBSFM_ERR_INTERNAL;
    if (sf_proj_has_duplicates(u, m, n, L.idx)) return SUBSFM_ERR_DUPLICATE_POINTS;
    for (i = 0; i < m; ++i) {
        st = sf_proj_image_basis(L.B + (size_t)i * n * 3, u + (size_t)i * n * 2, NULL, n);
        if (st != SUBSFM_OK) return st;
    }
    for (i = 0; i < m; ++i) L.mu[i] = 0.0; /* a shift just below 0 for the first update */
    /* step 1: q_ij = 1, the affine approximation */
    for (i = 0; i < m; ++i)
        for (j = 0; j < n; ++j) L.lam[(size_t)i * n + j] = 1.0 / sqrt((double)n);
    if ((st = sf_proj_fix_gauge(L.lam, m, n, o.depths)) != SUBSFM_OK) return st;

    memset(&res, 0, sizeof res);
    for (it = 0; it < o.max_iterations; ++it) {
        /* steps 2-4: sum of projections, proximity measure, reconstruction */
        st = o.dual ? reconstruct_dual(&L, u, m, n, &sig4, &sig5)
                    : reconstruct_primal(&L, u, m, n, o.tolerance, &sig4, &sig5);
        /* (a failed reconstruction can only be of an extrapolation, it > 0) */
        L.hist[it] = st == SUBSFM_OK ? sig5 : it > 0 ? L.hist[it - 1] : 0.0;
        /* Safeguard of the acceleration: extrapolated depths that lose rank,
         * or (below) whose residual |G(x) - x| grew, are dropped for the
         * plain step and the history restarts; the rejected step counts as
         * an iteration (it cost one). */
        if (extrapolated && (st != SUBSFM_OK || !(sig4 > SF_PROJ_RANK_TOL))) {
            reject_extrapolation(&L, mn);
            extrapolated = 0;
            res.iterations = it + 1;
            continue;
        }
        if (st != SUBSFM_OK) return st;
        if (!(sig4 > SF_PROJ_RANK_TOL)) return SUBSFM_ERR_DEGENERATE; /* rank(T) < 4 */
        /* step 6: the depths of every image from the reconstruction */
        for (i = 0; i < m; ++i) {
            double *li = L.lam_new + (size_t)i * n;
            const double *Bi = L.B + (size_t)i * n * 3;
            st = o.dual ? depth_update_dual(li, Bi, &L, n)
                        : sf_proj_depth_update_warm(li, L.mu + i, L.lam + (size_t)i * n, Bi, L.E, n, &L.ds);
            if (st != SUBSFM_OK) break;
        }
        /* step 7 (kinetic) or the balancing gauge */
        if (st == SUBSFM_OK) st = sf_proj_fix_gauge(L.lam_new, m, n, o.depths);
        change = st == SUBSFM_OK ? sf_proj_relative_change(L.lam_new, L.lam, mn) : INFINITY;
        res.iterations = it + 1;
        if (extrapolated && !(change <= accept_change)) {
            reject_extrapolation(&L, mn);
            extrapolated = 0;
            continue;
        }
        if (st != SUBSFM_OK) return st;
        accept_change = change * PROJ_ACCEL_GROWTH;
        /* no extrapolation for the last iteration: the outputs must come from
         * an accepted step */
        if (change < o.tolerance || L.depth == 0 || it + 2 >= o.max_iterations) {
            memcpy(L.lam, L.lam_new, sizeof(double) * mn);
            if (change < o.tolerance) { res.converged = 1; break; }
        } else {
            extrapolated = anderson_step(&L, L.lam, L.lam_new, mn);
        }
    }
    if (!sf_all_finite(L.lam, mn)) return SUBSFM_ERR_NO_CONVERGENCE;
    if ((st = exact_proximity(&L, m, n, &sig5)) != SUBSFM_OK) return st;
    if (res.iterations > 0) L.hist[res.iterations - 1] = sig5;
    /* section 5.1: cameras by least squares from (7), then sigma-hat (41) */
    if ((st = sf_proj_cameras(L.Pw, &sse, u, L.lam, L.E, m, n)) != SUBSFM_OK) return st;
    res.struct_size = sizeof(res);
    res.proximity = sig5;
    res.proximity_ratio = sig5 / sig4;
    res.sigma4 = sig4;
    res.sigma_hat = sf_proj_sigma_hat(sse, m, n);
    res.depth_change = change;
    res.inliers = n;

    if (P) memcpy(P, L.Pw, sizeof(double) * (size_t)m * 12);
    if (X)
        for (c = 0; c < 4; ++c)
            for (j = 0; j < n; ++j) X[(size_t)c * n + j] = L.E[(size_t)c * n + j];
    if (depths) memcpy(depths, L.lam, sizeof(double) * mn);
    if (history) memcpy(history, L.hist, sizeof(double) * (size_t)res.iterations);
    *out = res;
    return res.converged ? SUBSFM_OK : SUBSFM_NOT_CONVERGED;
}
