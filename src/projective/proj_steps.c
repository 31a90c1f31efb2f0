/* proj_steps.c - the numerical steps of paper 001 shared by the batch solver,
 * the dual form and the stream: image bases, the depth update (37)-(38), the
 * depth gauge, cameras and sigma-hat (41), the duplicate-track check. */
#include "projective/proj.h"
#include "core/linalg.h"
#include <math.h>

void sf_proj_depth_layout(sf_arena *a, sf_proj_depth_scratch *s, int n)
{
    size_t lw = 0;
    s->F = sf_arena_doubles(a, (size_t)n * 12);
    s->G = sf_arena_doubles(a, (size_t)n * 12);
    s->h = sf_arena_doubles(a, (size_t)n);
    s->K = sf_arena_doubles(a, 144);
    s->w = sf_arena_doubles(a, 12);
    if (sf_sym_eig_lwork('V', 12, &lw) != SUBSFM_OK) lw = 12 * 12 * 3;
    s->lwork = lw;
    s->work = sf_arena_doubles(a, lw);
}

/* q -= (q . p) p, twice (classical Gram-Schmidt with re-orthogonalisation
 * keeps the basis orthonormal to rounding even for pixel-sized columns). */
static void remove_component(double *q, const double *p, int n)
{
    int pass, j;
    for (pass = 0; pass < 2; ++pass) {
        double c = sf_dot(q, p, n);
        for (j = 0; j < n; ++j) q[j] -= c * p[j];
    }
}

subsfm_status sf_proj_image_basis(double *Q, const double *u, const double *w, int n)
{
    int k, j;
    for (j = 0; j < n; ++j) {
        double wj = w ? w[j] : 1.0;
        Q[j] = wj;
        Q[n + j] = wj * u[2 * j];
        Q[2 * n + j] = wj * u[2 * j + 1];
    }
    for (k = 0; k < 3; ++k) {
        double *q = Q + (size_t)k * n;
        double before = sqrt(sf_dot(q, q, n)), after;
        int p;
        for (p = 0; p < k; ++p) remove_component(q, Q + (size_t)p * n, n);
        after = sqrt(sf_dot(q, q, n));
        /* rank < 3: the column is (numerically) in the span of the others */
        if (!(after > 1e-12 * before) || !(after > 0.0)) return SUBSFM_ERR_DEGENERATE;
        for (j = 0; j < n; ++j) q[j] /= after;
    }
    return SUBSFM_OK;
}

/* rho(mu) = largest eigenvalue of K(mu) = F^T (D - mu)^-1 F, its eigenvector c
 * (in s->K column 11) and rho'(mu) = ||(D - mu)^-1 F c||^2. */
static subsfm_status secular_eval(double *rho, double *drho, double mu, int n,
                                  const sf_proj_depth_scratch *s)
{
    int j, c;
    subsfm_status st;
    double d = 0.0;
    for (c = 0; c < 12; ++c)
        for (j = 0; j < n; ++j) s->G[(size_t)c * n + j] = s->F[(size_t)c * n + j] / sqrt(s->h[j] - mu);
    sf_gemm('T', 'N', 12, 12, n, 1.0, s->G, n, s->G, n, 0.0, s->K, 12);
    st = sf_sym_eig('V', 12, s->K, 12, s->w, s->work, s->lwork);
    if (st != SUBSFM_OK) return st;
    *rho = s->w[11];
    for (j = 0; j < n; ++j) {
        double fc = 0.0;
        for (c = 0; c < 12; ++c) fc += s->F[(size_t)c * n + j] * s->K[11 * 12 + c];
        fc /= s->h[j] - mu;
        d += fc * fc;
    }
    *drho = d;
    return SUBSFM_OK;
}

subsfm_status sf_proj_depth_update(double *lam, const double *B, const double *E, int n,
                                   const sf_proj_depth_scratch *s)
{
    int j, k, c, it;
    double hmin = INFINITY, lo = 0.0, hi, mu = 0.0, rho = 0.0, drho = 0.0, norm = 0.0, sum = 0.0;
    subsfm_status st;
    /* (38) written out: sum_k diag(b_k) (I - E E^T) diag(b_k) = diag(h) - F F^T
     * with h_j = sum_k B_jk^2 and F = [diag(b_1) E, diag(b_2) E, diag(b_3) E]. */
    for (j = 0; j < n; ++j) {
        double h = 0.0;
        for (k = 0; k < 3; ++k) h += B[(size_t)k * n + j] * B[(size_t)k * n + j];
        s->h[j] = h;
        if (h < hmin) hmin = h;
    }
    for (k = 0; k < 3; ++k)
        for (c = 0; c < 4; ++c)
            for (j = 0; j < n; ++j)
                s->F[(size_t)(4 * k + c) * n + j] = B[(size_t)k * n + j] * E[(size_t)c * n + j];
    if (!(hmin > 0.0)) return SUBSFM_ERR_DEGENERATE;
    /* The smallest eigenvalue mu* of diag(h) - F F^T lies in [0, min h) (the
     * matrix is positive semi-definite and F F^T >= 0), where it is the root of
     * rho(mu) = 1; rho is increasing and convex there, so Newton steps from
     * the right of the root converge monotonically. Safeguarded by bisection. */
    hi = hmin;
    for (it = 0; it < 100; ++it) {
        double next;
        st = secular_eval(&rho, &drho, mu, n, s);
        if (st != SUBSFM_OK) return st;
        /* noise-free data put the root at 0 (to rounding) */
        if (fabs(1.0 - rho) <= 4e-16 || (mu == 0.0 && rho >= 1.0)) break;
        if (rho > 1.0) hi = mu;
        else lo = mu;
        next = mu + (1.0 - rho) / drho;
        if (!(drho > 0.0) || !(next >= lo && next <= hi)) next = 0.5 * (lo + hi);
        if (fabs(next - mu) <= 4e-16 * fabs(mu) || hi - lo <= 4e-16 * hi) break;
        mu = next;
    }
    st = secular_eval(&rho, &drho, mu, n, s);
    if (st != SUBSFM_OK) return st;
    /* eigenvector: lam = (D - mu)^-1 F c */
    for (j = 0; j < n; ++j) {
        double fc = 0.0;
        for (c = 0; c < 12; ++c) fc += s->F[(size_t)c * n + j] * s->K[11 * 12 + c];
        lam[j] = fc / (s->h[j] - mu);
        norm += lam[j] * lam[j];
        sum += lam[j];
    }
    norm = sqrt(norm);
    if (!(norm > 0.0) || !isfinite(norm)) return SUBSFM_ERR_NO_CONVERGENCE;
    if (sum < 0.0) norm = -norm;
    for (j = 0; j < n; ++j) lam[j] /= norm;
    return SUBSFM_OK;
}

subsfm_status sf_proj_fix_gauge(double *lam, int m, int n, int depths)
{
    int i, j;
    if (depths == SUBSFM_PROJ_DEPTHS_RELATIVE) return SUBSFM_OK;
    if (depths == SUBSFM_PROJ_DEPTHS_BALANCED) {
        /* Every image at unit norm first (a free scale per image): a stream
         * updates only its window, and a frozen frame kept at its balanced
         * scale would otherwise dominate every point's rms, leaving the
         * other images' depths badly scaled for the least-squares cameras. */
        for (i = 0; i < m; ++i) {
            double *li = lam + (size_t)i * n, norm = 0.0;
            for (j = 0; j < n; ++j) norm += li[j] * li[j];
            norm = sqrt(norm);
            if (!(norm > 0.0) || !isfinite(norm)) return SUBSFM_ERR_NO_CONVERGENCE;
            for (j = 0; j < n; ++j) li[j] /= norm;
        }
    }
    for (j = 0; j < n; ++j) {
        double scale = 0.0;
        if (depths == SUBSFM_PROJ_DEPTHS_KINETIC) {
            scale = lam[j]; /* (36): q_ij = lambda_ij / lambda_1j */
        } else {
            for (i = 0; i < m; ++i) scale += lam[(size_t)i * n + j] * lam[(size_t)i * n + j];
            scale = sqrt(scale / m);
        }
        if (!(fabs(scale) > 1e-300) || !isfinite(scale)) return SUBSFM_ERR_NO_CONVERGENCE;
        for (i = 0; i < m; ++i) lam[(size_t)i * n + j] /= scale;
    }
    return SUBSFM_OK;
}

double sf_proj_relative_change(const double *a, const double *b, size_t count)
{
    double mx = 0.0, ss = 0.0;
    size_t k;
    for (k = 0; k < count; ++k) {
        double d = fabs(a[k] - b[k]);
        if (!(d <= mx)) mx = d;
        ss += b[k] * b[k];
    }
    if (!(ss > 0.0)) return INFINITY;
    return mx / sqrt(ss / (double)count);
}

subsfm_status sf_proj_cameras(double *P, double *sse, const double *u, const double *lam,
                              const double *E, int m, int n)
{
    int i, j, r, c;
    double total = 0.0;
    for (i = 0; i < m; ++i) {
        const double *ui = u + (size_t)i * n * 2;
        const double *li = lam + (size_t)i * n;
        double *Pi = P + (size_t)i * 12;
        for (r = 0; r < 12; ++r) Pi[r] = 0.0;
        /* P_i = U_i Lambda_i X^+ with X^+ = E (section 5.1) */
        for (j = 0; j < n; ++j) {
            double row[3];
            row[0] = ui[2 * j] * li[j];
            row[1] = ui[2 * j + 1] * li[j];
            row[2] = li[j];
            for (r = 0; r < 3; ++r)
                for (c = 0; c < 4; ++c) Pi[r * 4 + c] += row[r] * E[(size_t)c * n + j];
        }
        for (j = 0; j < n; ++j) {
            double x[3];
            for (r = 0; r < 3; ++r) {
                x[r] = 0.0;
                for (c = 0; c < 4; ++c) x[r] += Pi[r * 4 + c] * E[(size_t)c * n + j];
            }
            if (!(fabs(x[2]) > 0.0)) return SUBSFM_ERR_NO_CONVERGENCE;
            {
                double du = x[0] / x[2] - ui[2 * j], dv = x[1] / x[2] - ui[2 * j + 1];
                total += du * du + dv * dv;
            }
        }
    }
    if (!isfinite(total)) return SUBSFM_ERR_NO_CONVERGENCE;
    *sse = total;
    return SUBSFM_OK;
}

double sf_proj_sigma_hat(double sse, int m, int n)
{
    /* (41): d = 2mn - 3n - 11m + 15 degrees of freedom of the residual */
    double d = 2.0 * m * n - 3.0 * n - 11.0 * m + 15.0;
    if (!(d > 0.0)) return 0.0;
    return sqrt(sse / d);
}

/* Lexicographic order of tracks j and l over every image coordinate. */
typedef struct tracks { const double *u; int m, n; } tracks;

static int track_compare(const double *u, int m, int n, int j, int l)
{
    int i, k;
    for (i = 0; i < m; ++i)
        for (k = 0; k < 2; ++k) {
            double a = u[((size_t)i * n + j) * 2 + k], b = u[((size_t)i * n + l) * 2 + k];
            if (a < b) return -1;
            if (a > b) return 1;
        }
    return 0;
}

static int track_less(const void *ctx, int j, int l)
{
    const tracks *t = (const tracks *)ctx;
    return track_compare(t->u, t->m, t->n, j, l) < 0;
}

int sf_proj_has_duplicates(const double *u, int m, int n, int *idx)
{
    tracks t;
    int j;
    /* sort, then compare neighbours: O(n log n) */
    t.u = u;
    t.m = m;
    t.n = n;
    sf_sort_indices(idx, n, track_less, &t);
    for (j = 0; j + 1 < n; ++j)
        if (track_compare(u, m, n, idx[j], idx[j + 1]) == 0) return 1;
    return 0;
}
