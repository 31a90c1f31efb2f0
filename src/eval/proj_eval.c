/* proj_eval.c - evaluation measures of paper 001: sigma-hat (41) of any
 * cameras and points, and those of section 5.1: the projective-to-Euclidean
 * fit M X = X_E diag(gamma) and the five-point projective invariant x6 / z6. */
#include "core/core.h"
#include "core/linalg.h"
#include <math.h>
#include <string.h>

subsfm_status subsfm_proj_euclidean_fit(double *rms, double *M, double *X_fit, const double *X_hat,
                                        const double *X_E, int n)
{
    /* Eliminating gamma_j = e_j^T M x_j / |e_j|^2 leaves
     *   min_{|M|_F = 1} sum_j |Pi_j M x_j|^2,  Pi_j = I - e_j e_j^T / |e_j|^2,
     * a 16 x 16 quadratic form N = sum_j (x_j x_j^T) (kron) Pi_j in vec(M)
     * (column-major vec: entry 4a + r is M[r][a]); M is its smallest
     * eigenvector. */
    double N[256], w[16], work[16 * 16 * 4], Mr[16], ss = 0.0, cen[3], spread = 0.0;
    size_t lw = 0;
    int j, a, b, r, s;
    subsfm_status st;
    if (rms == NULL || X_hat == NULL || X_E == NULL) return SUBSFM_ERR_NULL_POINTER;
    if (n < 5) return SUBSFM_ERR_BAD_SIZE;
    if (!sf_all_finite(X_hat, (size_t)4 * n) || !sf_all_finite(X_E, (size_t)4 * n)) return SUBSFM_ERR_NONFINITE;
    for (j = 0; j < n; ++j)
        if (X_E[(size_t)3 * n + j] == 0.0) return SUBSFM_ERR_POINT_AT_INFINITY;
    if ((st = sf_sym_eig_lwork('V', 16, &lw)) != SUBSFM_OK) return st;
    if (lw > sizeof work / sizeof work[0]) return SUBSFM_ERR_INTERNAL;
    /* Conditioning: gamma absorbs any scale of a column of X_hat, so each is
     * normalised to unit length; the Euclidean points are centred and scaled
     * to unit rms by a similarity S (undone below: M = S^-1 M'). */
    for (r = 0; r < 3; ++r) {
        cen[r] = 0.0;
        for (j = 0; j < n; ++j) cen[r] += X_E[(size_t)r * n + j] / X_E[(size_t)3 * n + j];
        cen[r] /= n;
    }
    for (j = 0; j < n; ++j)
        for (r = 0; r < 3; ++r) {
            double d = X_E[(size_t)r * n + j] / X_E[(size_t)3 * n + j] - cen[r];
            spread += d * d;
        }
    spread = sqrt(spread / n);
    if (!(spread > 0.0)) return SUBSFM_ERR_DEGENERATE;
    memset(N, 0, sizeof N);
    for (j = 0; j < n; ++j) {
        double e[4], x[4], ee = 0.0, xx = 0.0, Pi[16];
        for (r = 0; r < 3; ++r) e[r] = (X_E[(size_t)r * n + j] / X_E[(size_t)3 * n + j] - cen[r]) / spread;
        e[3] = 1.0;
        for (r = 0; r < 4; ++r) {
            x[r] = X_hat[(size_t)r * n + j];
            ee += e[r] * e[r];
            xx += x[r] * x[r];
        }
        if (!(xx > 0.0)) return SUBSFM_ERR_DEGENERATE;
        xx = sqrt(xx);
        for (r = 0; r < 4; ++r) x[r] /= xx;
        for (r = 0; r < 4; ++r)
            for (s = 0; s < 4; ++s) Pi[r * 4 + s] = (r == s ? 1.0 : 0.0) - e[r] * e[s] / ee;
        for (a = 0; a < 4; ++a)
            for (b = 0; b < 4; ++b)
                for (r = 0; r < 4; ++r)
                    for (s = 0; s < 4; ++s) N[(4 * b + s) * 16 + (4 * a + r)] += x[a] * x[b] * Pi[r * 4 + s];
    }
    if ((st = sf_sym_eig('V', 16, N, 16, w, work, lw)) != SUBSFM_OK) return st;
    if (!(w[1] > 1e-13 * w[15])) return SUBSFM_ERR_DEGENERATE; /* the fit is not unique */
    /* M = S^-1 M' with S^-1 = [spread I, cen; 0, 1] */
    for (a = 0; a < 4; ++a) {
        for (r = 0; r < 3; ++r) Mr[r * 4 + a] = spread * N[4 * a + r] + cen[r] * N[4 * a + 3];
        Mr[12 + a] = N[4 * a + 3];
    }
    for (j = 0; j < n; ++j) {
        double y[4], e3 = X_E[(size_t)3 * n + j];
        for (r = 0; r < 4; ++r) {
            y[r] = 0.0;
            for (a = 0; a < 4; ++a) y[r] += Mr[r * 4 + a] * X_hat[(size_t)a * n + j];
        }
        if (!(fabs(y[3]) > 0.0)) return SUBSFM_ERR_POINT_AT_INFINITY;
        for (r = 0; r < 3; ++r) {
            double d = y[r] / y[3] - X_E[(size_t)r * n + j] / e3;
            ss += d * d;
        }
    }
    if (!isfinite(ss)) return SUBSFM_ERR_POINT_AT_INFINITY;
    *rms = sqrt(ss / n);
    if (M) memcpy(M, Mr, sizeof Mr);
    if (X_fit)
        for (j = 0; j < n; ++j) {
            double y[4];
            for (r = 0; r < 4; ++r) {
                y[r] = 0.0;
                for (a = 0; a < 4; ++a) y[r] += Mr[r * 4 + a] * X_hat[(size_t)a * n + j];
            }
            for (r = 0; r < 3; ++r) X_fit[(size_t)r * n + j] = y[r] / y[3];
        }
    return SUBSFM_OK;
}

subsfm_status subsfm_proj_invariant(double *invariant, const double *X, int n)
{
    /* With B = [x1 x2 x3 x4] and B c = x5, the map A = (B diag(c))^-1 takes
     * x1..x4 to the unit vectors and x5 to (1,1,1,1); A x6 = diag(c)^-1 y with
     * B y = x6, so x6 / z6 = (y1 / c1) / (y3 / c3). */
    double Bm[16], rhs[8], v;
    int ipiv[4], r, k;
    subsfm_status st;
    if (invariant == NULL || X == NULL) return SUBSFM_ERR_NULL_POINTER;
    if (n < 6) return SUBSFM_ERR_BAD_SIZE;
    if (!sf_all_finite(X, (size_t)4 * n)) return SUBSFM_ERR_NONFINITE;
    for (k = 0; k < 4; ++k)
        for (r = 0; r < 4; ++r) {
            Bm[k * 4 + r] = X[(size_t)r * n + k]; /* column-major: column k is point k */
        }
    for (r = 0; r < 4; ++r) {
        rhs[r] = X[(size_t)r * n + 4];
        rhs[4 + r] = X[(size_t)r * n + 5];
    }
    st = sf_lu_solve(4, 2, Bm, 4, ipiv, rhs, 4);
    if (st == SUBSFM_ERR_RANK_DEFICIENT) return SUBSFM_ERR_DEGENERATE;
    if (st != SUBSFM_OK) return st;
    {
        /* four of the first five points coplanar: a (near-)singular U of the LU */
        double dmin = INFINITY, dmax = 0.0;
        for (k = 0; k < 4; ++k) {
            dmin = fmin(dmin, fabs(Bm[k * 4 + k]));
            dmax = fmax(dmax, fabs(Bm[k * 4 + k]));
        }
        if (!(dmin > 1e-12 * dmax)) return SUBSFM_ERR_DEGENERATE;
    }
    {
        double cmax = fmax(fmax(fabs(rhs[0]), fabs(rhs[1])), fmax(fabs(rhs[2]), fabs(rhs[3])));
        for (k = 0; k < 4; ++k)
            if (!(fabs(rhs[k]) > 1e-12 * cmax)) return SUBSFM_ERR_DEGENERATE; /* x5 coplanar with three */
    }
    if (!(fabs(rhs[6]) > 0.0)) return SUBSFM_ERR_DEGENERATE;
    v = (rhs[4] / rhs[0]) / (rhs[6] / rhs[2]);
    if (!isfinite(v)) return SUBSFM_ERR_DEGENERATE;
    *invariant = v;
    return SUBSFM_OK;
}

/* Every entry of the mask (NULL: none) is 0 or 1. */
static int mask_is_binary(const unsigned char *visible, size_t count)
{
    size_t k;
    for (k = 0; visible != NULL && k < count; ++k)
        if (visible[k] > 1) return 0;
    return 1;
}

/* Images that observe track j (every image without a mask). */
static int track_views(const unsigned char *visible, int m, int n, int j)
{
    int i, seen = 0;
    if (visible == NULL) return m;
    for (i = 0; i < m; ++i) seen += visible[(size_t)i * n + j];
    return seen;
}

/* Squared pixel distance between u[2] and the image of point j of X[4][n]
 * under Pi[3][4]; -1 when that image is at infinity. */
static double squared_distance(const double *Pi, const double *X, int n, int j, const double *u)
{
    double h[3], du, dv;
    int r;
    for (r = 0; r < 3; ++r)
        h[r] = Pi[4 * r] * X[j] + Pi[4 * r + 1] * X[(size_t)n + j] + Pi[4 * r + 2] * X[2 * (size_t)n + j] +
               Pi[4 * r + 3] * X[3 * (size_t)n + j];
    if (!(fabs(h[2]) > 0.0)) return -1.0;
    du = h[0] / h[2] - u[0];
    dv = h[1] / h[2] - u[1];
    return du * du + dv * dv;
}

/* Sum of squared distances over the observed entries of the tracks seen in
 * at least 2 images (those subsfm_proj_solve_visible() reconstructs), their
 * observations n_obs and their number n_used. */
static subsfm_status observed_sse(double *sse, int *n_obs, int *n_used, const double *u,
                                  const unsigned char *visible, const double *P, const double *X,
                                  int m, int n)
{
    int i, j;
    *sse = 0.0;
    *n_obs = *n_used = 0;
    for (j = 0; j < n; ++j) {
        int views = track_views(visible, m, n, j);
        if (views < 2) continue;
        *n_obs += views;
        ++*n_used;
        for (i = 0; i < m; ++i) {
            const double *uij = u + ((size_t)i * n + j) * 2;
            double s;
            if (visible && !visible[(size_t)i * n + j]) continue;
            if (!isfinite(uij[0]) || !isfinite(uij[1])) return SUBSFM_ERR_NONFINITE;
            s = squared_distance(P + 12 * (size_t)i, X, n, j, uij);
            if (s < 0.0) return SUBSFM_ERR_POINT_AT_INFINITY;
            *sse += s;
        }
    }
    return isfinite(*sse) ? SUBSFM_OK : SUBSFM_ERR_NONFINITE;
}

subsfm_status subsfm_proj_sigma_hat(double *sigma_hat, const double *u, const unsigned char *visible,
                                    const double *P, const double *X, int m, int n)
{
    double sse, d;
    int n_obs, n_used;
    subsfm_status st;
    if (sigma_hat == NULL || u == NULL || P == NULL || X == NULL) return SUBSFM_ERR_NULL_POINTER;
    if (m < 2 || n < 1) return SUBSFM_ERR_BAD_SIZE;
    if ((size_t)m > SIZE_MAX / (2 * sizeof(double)) / (size_t)n) return SUBSFM_ERR_SIZE_OVERFLOW;
    if (!mask_is_binary(visible, (size_t)m * (size_t)n)) return SUBSFM_ERR_BAD_OPTION;
    if (!sf_all_finite(P, (size_t)12 * m) || !sf_all_finite(X, (size_t)4 * n)) return SUBSFM_ERR_NONFINITE;
    st = observed_sse(&sse, &n_obs, &n_used, u, visible, P, X, m, n);
    if (st != SUBSFM_OK) return st;
    /* (41): sqrt(F / d), d = 2mn - 3n - 11m + 15 over the counted observations */
    d = 2.0 * n_obs - 3.0 * n_used - 11.0 * m + 15.0;
    if (!(d > 0.0)) return SUBSFM_ERR_BAD_SIZE;
    *sigma_hat = sqrt(sse / d);
    return SUBSFM_OK;
}
