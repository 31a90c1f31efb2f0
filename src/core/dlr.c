/* dlr.c - the smallest eigenpair of diag(d) - J J^T by its secular equation
 * (dlr.h). */
#include "core/dlr.h"
#include "core/linalg.h"
#include <math.h>

subsfm_status sf_dlr_scratch_layout(sf_arena *a, sf_dlr_scratch *s, int c)
{
    size_t lwork = 0;
    subsfm_status st = sf_sym_eig_lwork('V', c, &lwork);
    if (st != SUBSFM_OK) return st;
    s->M = sf_arena_doubles(a, (size_t)c * (size_t)c);
    s->ev = sf_arena_doubles(a, (size_t)c);
    s->work = sf_arena_doubles(a, lwork);
    s->lwork = lwork;
    return SUBSFM_OK;
}

/* M := I - J^T (D - lambda)^-1 J = I - Y^T W Y with W = (r^2 (D - lambda))^-1,
 * upper triangle (what sf_sym_eig reads). */
static void secular_matrix(double *M, const sf_dlr_matrix *g, double lambda)
{
    const int n = g->n, c = g->c;
    int p, a, b;
    for (b = 0; b < c; ++b)
        for (a = 0; a < c; ++a) M[a + b * c] = a == b ? 1.0 : 0.0;
    for (p = 0; p < n; ++p) {
        double wgt;
        if (g->r != NULL && !(g->r[p] > 0.0)) continue;
        wgt = g->r != NULL ? 1.0 / (g->r[p] * g->r[p] * (g->d[p] - lambda)) : 1.0 / (g->d[p] - lambda);
        for (b = 0; b < c; ++b) {
            double yb = wgt * g->Y[p + (size_t)b * n];
            for (a = 0; a <= b; ++a) M[a + b * c] -= g->Y[p + (size_t)a * n] * yb;
        }
    }
}

/* z := (D - lambda)^-1 J v for the unit eigenvector v (M's first column after
 * sf_sym_eig); returns |z|^2 = -m'(lambda). */
static double secular_vector(double *z, const sf_dlr_matrix *g, const double *v, double lambda)
{
    const int n = g->n, c = g->c;
    double nz = 0.0;
    int p, a;
    for (p = 0; p < n; ++p) {
        double acc = 0.0;
        if (g->r != NULL && !(g->r[p] > 0.0)) { z[p] = 0.0; continue; }
        for (a = 0; a < c; ++a) acc += g->Y[p + (size_t)a * n] * v[a];
        z[p] = g->r != NULL ? acc / (g->r[p] * (g->d[p] - lambda)) : acc / (g->d[p] - lambda);
        nz += z[p] * z[p];
    }
    return nz;
}

subsfm_status sf_dlr_smallest_eigpair(double *z, double *lambda_out, const sf_dlr_matrix *g,
                                      const sf_dlr_scratch *s)
{
    double lo = g->lower, hi = HUGE_VAL, lambda = g->lower > 0.0 ? g->lower : 0.0;
    int p, it;
    for (p = 0; p < g->n; ++p)
        if ((g->r == NULL || g->r[p] > 0.0) && g->d[p] < hi) hi = g->d[p];
    if (!(hi < HUGE_VAL)) return SUBSFM_ERR_DEGENERATE;
    for (it = 0; it < 100; ++it) {
        double m, nz, next;
        subsfm_status st;
        secular_matrix(s->M, g, lambda);
        st = sf_sym_eig('V', g->c, s->M, g->c, s->ev, s->work, s->lwork);
        if (st != SUBSFM_OK) return st;
        m = s->ev[0];
        nz = secular_vector(z, g, s->M, lambda);
        if (!(nz > 0.0) || !isfinite(nz)) return SUBSFM_ERR_DEGENERATE;
        if (fabs(m) <= g->tolerance) break;         /* the rounding level of M */
        if (lambda == g->lower && m < 0.0) break;   /* the root at the bound, to rounding */
        if (m > 0.0) lo = lambda; else hi = lambda;
        next = lambda + m / nz;                     /* Newton on m(lambda) = 0 */
        if (!(next > lo && next < hi)) next = lo > -HUGE_VAL ? 0.5 * (lo + hi) : hi - 1.0 - 2.0 * fabs(hi);
        if (!(hi - lo > 4e-16 * fabs(hi))) break;
        lambda = next;
    }
    if (lambda_out != NULL) *lambda_out = lambda;
    return SUBSFM_OK;
}
