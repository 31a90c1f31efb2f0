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
    memset(an->known, 0, sizeof an->known);
}

void sf_anderson_push(sf_anderson *an, const double *x, const double *gx)
{
    const int slots = an->depth + 1;
    double *f, *g;
    size_t i;
    an->newest = an->count == 0 ? 0 : (an->newest + 1) % slots;
    if (an->count < slots) ++an->count;
    /* the slot's old pair leaves both differences it took part in */
    an->known[an->newest] = 0;
    an->known[(an->newest + 1) % slots] = 0;
    f = an->f + (size_t)an->newest * an->dim;
    g = an->g + (size_t)an->newest * an->dim;
    for (i = 0; i < an->dim; ++i) {
        f[i] = gx[i] - x[i];
        g[i] = gx[i];
    }
}

/* The ring slot of the pair of age `age` (0: the newest), and its offset. */
static int slot_index(const sf_anderson *an, int age)
{
    const int slots = an->depth + 1;
    return (an->newest - age + slots) % slots;
}

static size_t slot_of(const sf_anderson *an, int age)
{
    return (size_t)slot_index(an, age) * an->dim;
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

/* The inner product of the differences of ages a and b (a >= b): the factors
 * in this order at every age, so that a kept product has the bits a fresh
 * one would have. */
static double difference_dot(const double *const *f, int a, int b, size_t dim)
{
    double s = 0.0;
    size_t i;
    for (i = 0; i < dim; ++i) s += (f[a][i] - f[a + 1][i]) * (f[b][i] - f[b + 1][i]);
    return s;
}

/* gamma from the normal equations of min |f_k - dF gamma|. The products of
 * the differences come from an->M where both are known (every mix uses every
 * difference held, so a known pair was computed together). After a push only
 * the newest difference (age 0) is new: its products with every difference
 * and the right-hand side (f_k is new at every mix) are summed in one pass,
 * each sum over i in order with the factors as difference_dot has them. */
static int gamma_normal(double *gamma, sf_anderson *an, int m)
{
    enum { L = SF_ANDERSON_MAX_DEPTH, S = SF_ANDERSON_MAX_DEPTH + 1 };
    double M[L * L], rhs[L], col[L];
    const double *f[L + 1];
    int slot[L + 1], only_newest = 1, a, b;
    size_t i;
    for (a = 0; a <= m; ++a) {
        slot[a] = slot_index(an, a);
        f[a] = an->f + (size_t)slot[a] * an->dim;
    }
    for (a = 1; a < m; ++a) only_newest = only_newest && an->known[slot[a]];
    for (a = 0; a < m; ++a) rhs[a] = col[a] = 0.0;
    if (only_newest) {
        for (i = 0; i < an->dim; ++i) {
            const double d0 = f[0][i] - f[1][i], fk = f[0][i];
            for (a = 0; a < m; ++a) {
                const double da = f[a][i] - f[a + 1][i];
                col[a] += da * d0;
                rhs[a] += da * fk;
            }
        }
        for (a = 0; a < m; ++a) an->M[slot[a] + S * slot[0]] = an->M[slot[0] + S * slot[a]] = col[a];
    } else {
        for (a = 0; a < m; ++a) {
            for (b = 0; b <= a; ++b)
                an->M[slot[a] + S * slot[b]] = an->M[slot[b] + S * slot[a]] = difference_dot(f, a, b, an->dim);
            for (i = 0; i < an->dim; ++i) rhs[a] += (f[a][i] - f[a + 1][i]) * f[0][i];
        }
    }
    for (a = 0; a < m; ++a) {
        for (b = 0; b <= a; ++b) M[a + L * b] = M[b + L * a] = an->M[slot[a] + S * slot[b]];
        an->known[slot[a]] = 1;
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
    const double *g[SF_ANDERSON_MAX_DEPTH + 1];
    size_t i;
    int a, ok;
    if (m < 1) return 0;
    ok = an->solver == SF_ANDERSON_LSTSQ ? gamma_lstsq(gamma, an, m) : gamma_normal(gamma, an, m);
    if (!ok) return 0;
    for (a = 0; a <= m; ++a) g[a] = an->g + slot_of(an, a);
    for (i = 0; i < an->dim; ++i) {
        double v = g[0][i];
        for (a = 0; a < m; ++a) v -= gamma[a] * (g[a][i] - g[a + 1][i]);
        out[i] = v;
    }
    return sf_all_finite(out, an->dim);
}
