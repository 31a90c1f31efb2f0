/* proj_solve.c - batch iterative projective factorization (paper 001,
 * sections 3-4): primal form through the thin SVD of the stacked image bases,
 * dual affine-shape form (34)-(35), (40) through n x n eigenproblems. */
#include "projective/proj.h"
#include "core/linalg.h"
#include <limits.h>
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
}

/* Options with defaults for the fields a shorter (older) struct lacks. */
static subsfm_status read_options(subsfm_proj_options *o, const subsfm_proj_options *in)
{
    subsfm_proj_options_init(o);
    if (in == NULL) return SUBSFM_OK;
    if (in->struct_size != sizeof(*in)) return SUBSFM_ERR_BAD_STRUCT_SIZE;
    *o = *in;
    if (o->max_iterations < 1 || !(o->tolerance > 0.0 && o->tolerance < 1.0) ||
        o->depths < SUBSFM_PROJ_DEPTHS_BALANCED || o->depths > SUBSFM_PROJ_DEPTHS_KINETIC ||
        (o->dual != 0 && o->dual != 1))
        return SUBSFM_ERR_BAD_OPTION;
    return SUBSFM_OK;
}

static subsfm_status check_sizes(int m, int n, int dual)
{
    double d = 2.0 * m * n - 3.0 * n - 11.0 * m + 15.0;
    if (m < 2 || n < 6 || !(d > 0.0)) return SUBSFM_ERR_BAD_SIZE;
    /* LAPACK takes int dimensions: the n x 3m stack must be addressable */
    if ((double)n * 12.0 > (double)INT_MAX || 3.0 * m > (double)INT_MAX / 2) return SUBSFM_ERR_BAD_SIZE;
    if (dual && n > SUBSFM_PROJ_DUAL_MAX_POINTS) return SUBSFM_ERR_BAD_SIZE;
    return SUBSFM_OK;
}

typedef struct solve_layout {
    double *B;        /* m blocks of n x 3: orthonormal bases of the image rows */
    double *lam;      /* lam[m][n] current depths */
    double *lam_new;  /* lam[m][n] next depths */
    double *Wt;       /* n x 3m: bases of Lambda_i D_i (W^T); destroyed by the SVD */
    double *Ul;       /* n x min(n, 3m): left singular vectors */
    double *s;        /* min(n, 3m) singular values */
    double *E;        /* n x 4: reconstruction X^T */
    double *hist;     /* max_iterations proximities */
    double *Pw;       /* m x 12 cameras */
    int *idx;         /* n: duplicate check */
    double *lwork_buf; size_t lwork; /* SVD (primal) or dsyev n (dual) */
    sf_proj_depth_scratch ds;
    double *Mm, *C, *Ad, *ev; /* dual: n x n M and eigenvectors, S S^T, (40) matrix; n eigenvalues */
} solve_layout;

static subsfm_status solve_layout_compute(sf_arena *a, solve_layout *L, int m, int n,
                                          const subsfm_proj_options *o)
{
    size_t mn = (size_t)m * n;
    int k = n < 3 * m ? n : 3 * m;
    subsfm_status st;
    L->B = sf_arena_doubles(a, mn * 3);
    L->lam = sf_arena_doubles(a, mn);
    L->lam_new = sf_arena_doubles(a, mn);
    L->Wt = sf_arena_doubles(a, mn * 3);
    L->E = sf_arena_doubles(a, (size_t)n * 4);
    L->hist = sf_arena_doubles(a, (size_t)o->max_iterations);
    L->Pw = sf_arena_doubles(a, (size_t)m * 12);
    L->idx = sf_arena_ints(a, (size_t)n);
    sf_proj_depth_layout(a, &L->ds, n);
    if (!o->dual) {
        L->Ul = sf_arena_doubles(a, (size_t)n * k);
        L->s = sf_arena_doubles(a, (size_t)k);
        st = sf_svd_lwork('S', 'N', n, 3 * m, &L->lwork);
        L->Mm = L->C = L->Ad = L->ev = NULL;
    } else {
        size_t nn = (size_t)n * n;
        L->Ul = L->s = NULL;
        L->Mm = sf_arena_doubles(a, nn);
        L->C = sf_arena_doubles(a, nn);
        L->Ad = sf_arena_doubles(a, nn);
        L->ev = sf_arena_doubles(a, (size_t)n);
        st = sf_sym_eig_lwork('V', n, &L->lwork);
    }
    if (st != SUBSFM_OK) return st;
    L->lwork_buf = sf_arena_doubles(a, L->lwork);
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
    if ((st = check_sizes(m, n, o.dual)) != SUBSFM_OK) return st;
    sf_arena_measure(&a);
    if ((st = solve_layout_compute(&a, &L, m, n, &o)) != SUBSFM_OK) return st;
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
 * and the eigenvectors of T are the left singular vectors of W^T. */
static subsfm_status reconstruct_primal(const solve_layout *L, const double *u, int m, int n,
                                        double *sig4, double *sig5)
{
    subsfm_status st = stack_depth_weighted_bases(L->Wt, u, L->lam, m, n);
    if (st != SUBSFM_OK) return st;
    st = sf_svd('S', 'N', n, 3 * m, L->Wt, n, L->s, L->Ul, n, NULL, 1, L->lwork_buf, L->lwork);
    if (st != SUBSFM_OK) return st;
    memcpy(L->E, L->Ul, sizeof(double) * (size_t)n * 4);
    *sig4 = L->s[3] * L->s[3] / m;
    *sig5 = L->s[4] * L->s[4] / m;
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
    sf_gemm('N', 'T', n, n, n - 4, 1.0, L->Mm + (size_t)n * 4, n, L->Mm + (size_t)n * 4, n, 0.0, L->C, n);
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
    for (k = 0; k < nn; ++k) L->Ad[k] *= L->C[k];
    st = sf_sym_eig('V', n, L->Ad, n, L->ev, L->lwork_buf, L->lwork);
    if (st != SUBSFM_OK) return st;
    for (j = 0; j < n; ++j) { norm += L->Ad[j] * L->Ad[j]; sum += L->Ad[j]; }
    norm = sqrt(norm);
    if (!(norm > 0.0)) return SUBSFM_ERR_NO_CONVERGENCE;
    if (sum < 0.0) norm = -norm;
    for (j = 0; j < n; ++j) lam[j] = L->Ad[j] / norm;
    return SUBSFM_OK;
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
    solve_layout L;
    sf_arena a;
    subsfm_proj_info res;
    subsfm_status st;
    size_t need, mn;
    int i, j, it, c;
    double sig4 = 0.0, sig5 = 0.0, sse = 0.0, change = INFINITY;

    if (u == NULL || info == NULL) return SUBSFM_ERR_NULL_POINTER;
    if (info->struct_size != sizeof(subsfm_proj_info)) return SUBSFM_ERR_BAD_STRUCT_SIZE;
    if ((st = subsfm_proj_workspace_size(&need, m, n, opts)) != SUBSFM_OK) return st;
    read_options(&o, opts);
    if ((st = sf_workspace_check(work, work_size, need)) != SUBSFM_OK) return st;
    mn = (size_t)m * n;
    if (!sf_all_finite(u, mn * 2)) return SUBSFM_ERR_NONFINITE;
    if (all_images_identical(u, m, n)) return SUBSFM_ERR_NO_MOTION;

    sf_arena_init(&a, work, work_size);
    if ((st = solve_layout_compute(&a, &L, m, n, &o)) != SUBSFM_OK) return st;
    if (a.exhausted || a.overflow) return SUBSFM_ERR_INTERNAL;
    if (sf_proj_has_duplicates(u, m, n, L.idx)) return SUBSFM_ERR_DUPLICATE_POINTS;
    for (i = 0; i < m; ++i) {
        st = sf_proj_image_basis(L.B + (size_t)i * n * 3, u + (size_t)i * n * 2, NULL, n);
        if (st != SUBSFM_OK) return st;
    }
    /* step 1: q_ij = 1, the affine approximation */
    for (i = 0; i < m; ++i)
        for (j = 0; j < n; ++j) L.lam[(size_t)i * n + j] = 1.0 / sqrt((double)n);
    if ((st = sf_proj_fix_gauge(L.lam, m, n, o.depths)) != SUBSFM_OK) return st;

    memset(&res, 0, sizeof res);
    for (it = 0; it < o.max_iterations; ++it) {
        /* steps 2-4: sum of projections, proximity measure, reconstruction */
        st = o.dual ? reconstruct_dual(&L, u, m, n, &sig4, &sig5)
                    : reconstruct_primal(&L, u, m, n, &sig4, &sig5);
        if (st != SUBSFM_OK) return st;
        L.hist[it] = sig5;
        if (!(sig4 > SF_PROJ_RANK_TOL)) return SUBSFM_ERR_DEGENERATE; /* rank(T) < 4 */
        /* step 6: the depths of every image from the reconstruction */
        for (i = 0; i < m; ++i) {
            double *li = L.lam_new + (size_t)i * n;
            const double *Bi = L.B + (size_t)i * n * 3;
            st = o.dual ? depth_update_dual(li, Bi, &L, n) : sf_proj_depth_update(li, Bi, L.E, n, &L.ds);
            if (st != SUBSFM_OK) return st;
        }
        /* step 7 (kinetic) or the balancing gauge */
        if ((st = sf_proj_fix_gauge(L.lam_new, m, n, o.depths)) != SUBSFM_OK) return st;
        change = sf_proj_relative_change(L.lam_new, L.lam, mn);
        memcpy(L.lam, L.lam_new, sizeof(double) * mn);
        res.iterations = it + 1;
        if (change < o.tolerance) { res.converged = 1; break; }
    }
    if (!sf_all_finite(L.lam, mn)) return SUBSFM_ERR_NO_CONVERGENCE;
    /* section 5.1: cameras by least squares from (7), then sigma-hat (41) */
    if ((st = sf_proj_cameras(L.Pw, &sse, u, L.lam, L.E, m, n)) != SUBSFM_OK) return st;
    res.struct_size = sizeof(res);
    res.proximity = sig5;
    res.proximity_ratio = sig5 / sig4;
    res.sigma4 = sig4;
    res.sigma_hat = sf_proj_sigma_hat(sse, m, n);
    res.depth_change = change;

    if (P) memcpy(P, L.Pw, sizeof(double) * (size_t)m * 12);
    if (X)
        for (c = 0; c < 4; ++c)
            for (j = 0; j < n; ++j) X[(size_t)c * n + j] = L.E[(size_t)c * n + j];
    if (depths) memcpy(depths, L.lam, sizeof(double) * mn);
    if (history) memcpy(history, L.hist, sizeof(double) * (size_t)res.iterations);
    write_info(info, &res);
    return res.converged ? SUBSFM_OK : SUBSFM_NOT_CONVERGED;
}
