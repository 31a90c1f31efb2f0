/* anderson.c - Anderson acceleration of a fixed-point iteration (dlr.h): a
 * ring of the last depth + 1 pairs (f_j = G(x_j) - x_j, G(x_j)) and the
 * extrapolation from their differences. */
#include "core/dlr.h"
#include "core/linalg.h"
#include <math.h>
#include <string.h>

subsfm_status sf_anderson_layout(sf_arena *a, sf_anderson *an, int depth, size_t dim, int solver)
{
    int *ov = &a->overflow;
    if (depth < 1 || depth > SF_ANDERSON_MAX_DEPTH) return SUBSFM_ERR_INTERNAL;
    memset(an, 0, sizeof *an);
    an->depth = depth;
    an->solver = solver;
    an->dim = dim;
    an->f = sf_arena_doubles(a, sf_size_mul((size_t)depth + 1, dim, ov));
    an->g = sf_arena_doubles(a, sf_size_mul((size_t)depth + 1, dim, ov));
    if (solver == SF_ANDERSON_LSTSQ) {
        subsfm_status st;
        if (dim > (size_t)INT32_MAX) return SUBSFM_ERR_SIZE_OVERFLOW;
        st = sf_lstsq_lwork((int)dim, depth, 1, &an->lwork);
        if (st != SUBSFM_OK) return st;
        an->A = sf_arena_doubles(a, sf_size_mul((size_t)depth, dim, ov));
        an->rhs = sf_arena_doubles(a, dim);
        an->work = sf_arena_doubles(a, an->lwork);
    }
    return SUBSFM_OK;
}

void sf_anderson_reset(sf_anderson *an)
{
    an->count = 0;
    an->newest = 0;
}

void sf_anderson_push(sf_anderson *an, const double *x, const double *gx)
{
    const int slots = an->depth + 1;
    double *f, *g;
    size_t i;
    an->newest = an->count == 0 ? 0 : (an->newest + 1) % slots;
    if (an->count < slots) ++an->count;
    f = an->f + (size_t)an->newest * an->dim;
    g = an->g + (size_t)an->newest * an->dim;
    for (i = 0; i < an->dim; ++i) {
        f[i] = gx[i] - x[i];
        g[i] = gx[i];
    }
}

/* The pair of age `age` (0: the newest). */
static size_t slot_of(const sf_anderson *an, int age)
{
    const int slots = an->depth + 1;
    return (size_t)((an->newest - age + slots) % slots) * an->dim;
}

const double *sf_anderson_newest_g(const sf_anderson *an)
{
    return an->count > 0 ? an->g + slot_of(an, 0) : NULL;
}

/* gamma (m) := M^-1 rhs by Gaussian elimination with partial pivoting, M
 * (m x m, stride SF_ANDERSON_MAX_DEPTH) symmetric. 0 when a pivot is below
 * 1e-12 of the largest diagonal entry. */
static int solve_small(double *gamma, const double *M, const double *rhs, int m)
{
    enum { L = SF_ANDERSON_MAX_DEPTH };
    double Mw[L * L], scale = 0.0;
    int a, b, i, piv;
    for (a = 0; a < m; ++a) {
        for (b = 0; b < m; ++b) Mw[a + L * b] = M[a + L * b];
        gamma[a] = rhs[a];
        if (M[a + L * a] > scale) scale = M[a + L * a];
    }
    if (!(scale > 0.0)) return 0;
    for (a = 0; a < m; ++a) {
        double best = 0.0;
        piv = a;
        for (b = a; b < m; ++b)
            if (fabs(Mw[b + L * a]) > best) { best = fabs(Mw[b + L * a]); piv = b; }
        if (!(best > 1e-12 * scale)) return 0;
        if (piv != a) {
            for (b = 0; b < m; ++b) {
                double t = Mw[a + L * b]; Mw[a + L * b] = Mw[piv + L * b]; Mw[piv + L * b] = t;
            }
            { double t = gamma[a]; gamma[a] = gamma[piv]; gamma[piv] = t; }
        }
        for (b = a + 1; b < m; ++b) {
            double f = Mw[b + L * a] / Mw[a + L * a];
            for (i = a; i < m; ++i) Mw[b + L * i] -= f * Mw[a + L * i];
            gamma[b] -= f * gamma[a];
        }
    }
    for (a = m - 1; a >= 0; --a) {
        for (b = a + 1; b < m; ++b) gamma[a] -= Mw[a + L * b] * gamma[b];
        gamma[a] /= Mw[a + L * a];
    }
    return 1;
}

/* gamma from the normal equations of min |f_k - dF gamma|. */
static int gamma_normal(double *gamma, const sf_anderson *an, int m)
{
    enum { L = SF_ANDERSON_MAX_DEPTH };
    double M[L * L], rhs[L];
    const double *fk = an->f + slot_of(an, 0);
    size_t i;
    int a, b;
    for (a = 0; a < m; ++a) {
        /* column a: the difference of the pairs of age a + 1 -> a */
        const double *f1 = an->f + slot_of(an, a), *f0 = an->f + slot_of(an, a + 1);
        double r = 0.0;
        for (b = 0; b <= a; ++b) {
            const double *h1 = an->f + slot_of(an, b), *h0 = an->f + slot_of(an, b + 1);
            double s = 0.0;
            for (i = 0; i < an->dim; ++i) s += (f1[i] - f0[i]) * (h1[i] - h0[i]);
            M[a + L * b] = M[b + L * a] = s;
        }
        for (i = 0; i < an->dim; ++i) r += (f1[i] - f0[i]) * fk[i];
        rhs[a] = r;
    }
    return solve_small(gamma, M, rhs, m);
}

/* gamma from the least squares min |f_k - dF gamma| by Householder QR. */
static int gamma_lstsq(double *gamma, const sf_anderson *an, int m)
{
    const double *fk = an->f + slot_of(an, 0);
    size_t i;
    int a;
    for (a = 0; a < m; ++a) {
        const double *f1 = an->f + slot_of(an, a), *f0 = an->f + slot_of(an, a + 1);
        double *col = an->A + (size_t)a * an->dim;
        for (i = 0; i < an->dim; ++i) col[i] = f1[i] - f0[i];
    }
    memcpy(an->rhs, fk, sizeof(double) * an->dim);
    if (sf_lstsq((int)an->dim, m, 1, an->A, (int)an->dim, an->rhs, (int)an->dim, an->work, an->lwork) != SUBSFM_OK)
        return 0;
    for (a = 0; a < m; ++a) gamma[a] = an->rhs[a];
    return sf_all_finite(gamma, (size_t)m);
}

int sf_anderson_mix(double *out, sf_anderson *an)
{
    const int m = an->count - 1 < an->depth ? an->count - 1 : an->depth;
    double gamma[SF_ANDERSON_MAX_DEPTH];
    const double *gk;
    size_t i;
    int a, ok;
    if (m < 1) return 0;
    ok = an->solver == SF_ANDERSON_LSTSQ ? gamma_lstsq(gamma, an, m) : gamma_normal(gamma, an, m);
    if (!ok) return 0;
    gk = an->g + slot_of(an, 0);
    for (i = 0; i < an->dim; ++i) {
        double v = gk[i];
        for (a = 0; a < m; ++a) {
            const double *g1 = an->g + slot_of(an, a), *g0 = an->g + slot_of(an, a + 1);
            v -= gamma[a] * (g1[i] - g0[i]);
        }
        out[i] = v;
    }
    return sf_all_finite(out, an->dim);
}
