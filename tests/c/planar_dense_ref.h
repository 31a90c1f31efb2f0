/* planar_dense_ref.h - the dense path of the planar systems, kept as the test
 * reference of the structured one (planar_structured.c): G formed as a
 * (k + e) x (k + e) matrix from the system, a known eigenvector u deflated by a
 * Householder reflector, then the smallest eigenvector by inverse iteration
 * with the Cholesky factor of G + 1e-12 max(diag G) from the vector of ones
 * (60 steps, squared change below 1e-28), dsyev when it does not settle: the
 * planar steps as they were before the structured systems (f712dd9).
 * Header-only (allocates: tests only); include after testutil.h. */
#ifndef SUBSFM_PLANAR_DENSE_REF_H
#define SUBSFM_PLANAR_DENSE_REF_H

#include "core/linalg.h"
#include "smallbase/planar_structured.h"

/* G of the system, unscaled K (n x n, n = k + e). */
static void planar_dense_ref_form(double *G, const sf_dlr *s)
{
    const int k = s->k, n = k + s->e;
    int i, j, c;
    for (j = 0; j < n; ++j)
        for (i = 0; i < n; ++i) G[i + (size_t)j * n] = i == j ? (i < k ? s->d[i] : 1.0) : 0.0;
    for (j = 0; j < k; ++j)
        for (i = 0; i < k; ++i) {
            double v = 0.0;
            for (c = 0; c < s->c; ++c) v += s->K[i + (size_t)c * k] * s->K[j + (size_t)c * k];
            G[i + (size_t)j * n] -= v;
        }
    for (c = 0; c < s->e; ++c)
        for (i = 0; i < k; ++i)
            G[i + (size_t)(k + c) * n] = G[k + c + (size_t)i * n] = s->K[i + (size_t)(s->c + c) * k];
}

/* The null vector of the dense n x n G (destroyed) into x: acc_null_vector of
 * planar.c at f712dd9. */
static subsfm_status planar_dense_ref_null_vector(double *x, double *G, int n, int rows)
{
    double *f = malloc(sizeof(double) * (size_t)n * n), *prev = malloc(sizeof(double) * n), dmax = 0.0;
    double *w = malloc(sizeof(double) * n), *work;
    size_t lw = 0;
    int i, it;
    subsfm_status st = SUBSFM_OK;
    if (rows < n - 1) { free(f); free(prev); free(w); return SUBSFM_ERR_DEGENERATE; }
    for (i = 0; i < n; ++i)
        if (G[i + (size_t)i * n] > dmax) dmax = G[i + (size_t)i * n];
    if (!(dmax > 0.0) || !isfinite(dmax)) { free(f); free(prev); free(w); return SUBSFM_ERR_DEGENERATE; }
    memcpy(f, G, sizeof(double) * (size_t)n * n);
    for (i = 0; i < n; ++i) f[i + (size_t)i * n] += 1e-12 * dmax;
    if (sf_cholesky(n, f, n) == SUBSFM_OK) {
        for (i = 0; i < n; ++i) x[i] = 1.0 / sqrt((double)n);
        for (it = 0; it < 60; ++it) {
            double nr, diff = 0.0, sgn;
            memcpy(prev, x, sizeof(double) * n);
            if (sf_cholesky_solve(n, 1, f, n, x, n) != SUBSFM_OK) break;
            nr = sqrt(sf_dot(x, x, n));
            if (!(nr > 0.0) || !isfinite(nr)) break;
            sgn = sf_dot(x, prev, n) < 0.0 ? -1.0 : 1.0;
            for (i = 0; i < n; ++i) {
                double e;
                x[i] /= nr;
                e = x[i] - sgn * prev[i];
                diff += e * e;
            }
            if (diff < 1e-28) { free(f); free(prev); free(w); return SUBSFM_OK; }
        }
    }
    sf_sym_eig_lwork('V', n, &lw);
    work = malloc(sizeof(double) * (lw + 1));
    st = sf_sym_eig('V', n, G, n, w, work, lw);
    if (st == SUBSFM_OK) memcpy(x, G, sizeof(double) * n);
    free(work); free(f); free(prev); free(w);
    return st;
}

/* The dense path without the rescue of a localised answer. */
static subsfm_status planar_dense_ref_plain(double *x, sf_dlr *s)
{
    const int k = s->k, n = k + s->e;
    double *G = malloc(sizeof(double) * (size_t)n * n);
    subsfm_status st;
    planar_dense_ref_form(G, s);
    if (s->u == NULL) {
        st = planar_dense_ref_null_vector(x, G, n, s->rows);
    } else {
        /* single b: P0 (Householder, P0 e_0 = +-u) G P0, the trailing block */
        double *v = malloc(sizeof(double) * k), *g = malloc(sizeof(double) * k), vtv, beta, cvu, d = 0.0;
        double *y = malloc(sizeof(double) * k);
        int i, q;
        memcpy(v, s->u, sizeof(double) * k);
        v[0] += v[0] >= 0.0 ? 1.0 : -1.0;
        vtv = sf_dot(v, v, k);
        beta = 2.0 / vtv;
        for (i = 0; i < k; ++i) g[i] = sf_dot(G + (size_t)i * k, v, k);
        cvu = sf_dot(v, g, k);
        for (q = 0; q < k; ++q)
            for (i = 0; i < k; ++i)
                G[i + (size_t)q * k] += -beta * (v[i] * g[q] + g[i] * v[q]) + beta * beta * cvu * v[i] * v[q];
        for (q = 1; q < k; ++q)
            for (i = 1; i < k; ++i) G[(i - 1) + (size_t)(q - 1) * (k - 1)] = G[i + (size_t)q * k];
        st = planar_dense_ref_null_vector(y, G, k - 1, s->rows);
        if (st == SUBSFM_OK) {
            x[0] = 0.0;
            for (i = 1; i < k; ++i) x[i] = y[i - 1];
            for (i = 1; i < k; ++i) d += v[i] * x[i];
            for (i = 0; i < k; ++i) x[i] -= 2.0 * d / vtv * v[i];
        }
        free(v); free(g); free(y);
    }
    free(G);
    return st;
}

/* The rescue of sf_dlr_smallest on the dense G (e = 0, no u): while the
 * answer has more than half its weight on a coordinate p with G_pp below 1e-2
 * of the mean diagonal (at most twice), every coordinate with G_qq below that
 * bound is left out (G restricted to the others, zeros there). */
static subsfm_status planar_dense_ref_smallest(double *x, sf_dlr *s)
{
    const int k = s->k;
    double *G, *Gr, *xr, *gd;
    int *keep, round, p, q, kept;
    subsfm_status st = planar_dense_ref_plain(x, s);
    if (st != SUBSFM_OK || s->e != 0 || s->u != NULL) return st;
    G = malloc(sizeof(double) * (size_t)k * k);
    Gr = malloc(sizeof(double) * (size_t)k * k);
    xr = malloc(sizeof(double) * k);
    gd = malloc(sizeof(double) * k);
    keep = malloc(sizeof(int) * k);
    planar_dense_ref_form(G, s);
    for (p = 0; p < k; ++p) { keep[p] = 1; gd[p] = G[p + (size_t)p * k]; }
    for (round = 0; round < 2 && st == SUBSFM_OK; ++round) {
        double big = 0.0, mean = 0.0;
        int at = 0;
        for (p = 0; p < k; ++p) {
            mean += gd[p] / k; /* the left-out coordinates count with G_pp = 0 */
            if (x[p] * x[p] > big) { big = x[p] * x[p]; at = p; }
        }
        if (!(big > 0.5) || !(gd[at] < 1e-2 * mean)) break;
        for (p = 0; p < k; ++p)
            if (gd[p] < 1e-2 * mean) { keep[p] = 0; gd[p] = 0.0; }
        for (q = 0, kept = 0; q < k; ++q) {
            int i, r = 0;
            if (!keep[q]) continue;
            for (i = 0; i < k; ++i)
                if (keep[i]) Gr[r++ + (size_t)kept * k] = G[i + (size_t)q * k];
            ++kept;
        }
        for (q = 0; q < kept; ++q) /* packed with ld kept */
            for (p = 0; p < kept; ++p) Gr[p + (size_t)q * kept] = Gr[p + (size_t)q * k];
        st = planar_dense_ref_null_vector(xr, Gr, kept, s->rows);
        for (p = 0, q = 0; p < k && st == SUBSFM_OK; ++p) x[p] = keep[p] ? xr[q++] : 0.0;
    }
    free(G); free(Gr); free(xr); free(gd); free(keep);
    return st;
}

#endif
