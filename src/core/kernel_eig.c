/* kernel_eig.c - symmetric eigen-decomposition in a fixed order of
 * operations (kernels.h): Householder reduction to tridiagonal form with the
 * transformations accumulated (EISPACK tred2), then the implicit QL
 * iteration with Wilkinson-type shifts on the tridiagonal matrix, rotating
 * the accumulated vectors (EISPACK tql2); Wilkinson and Reinsch, Handbook for
 * Automatic Computation II (1971), as transcribed in JAMA. In place on a. */
#include "kernels.h"
#include <float.h>
#include <math.h>

#define V(i, j) a[(i) + (size_t)(j) * lda]

/* One Householder step of tred2 on rows / columns 0..i: annihilates row i
 * left of its subdiagonal. d holds row i-1 of the current matrix on entry;
 * e[i] receives the subdiagonal, d[i] the step's h (0: no reflection). */
static void tred2_step(int i, double *a, int lda, double *d, double *e)
{
    double scale = 0.0, h = 0.0, f, g, hh;
    int j, k;
    for (k = 0; k < i; ++k) scale += fabs(d[k]);
    if (scale == 0.0) {
        e[i] = d[i - 1];
        for (j = 0; j < i; ++j) {
            d[j] = V(i - 1, j);
            V(i, j) = 0.0;
            V(j, i) = 0.0;
        }
        d[i] = 0.0;
        return;
    }
    for (k = 0; k < i; ++k) {
        d[k] /= scale;
        h += d[k] * d[k];
    }
    f = d[i - 1];
    g = sqrt(h);
    if (f > 0) g = -g;
    e[i] = scale * g;
    h -= f * g;
    d[i - 1] = f - g;
    for (j = 0; j < i; ++j) e[j] = 0.0;
    for (j = 0; j < i; ++j) { /* e = A u (the lower triangle holds A) */
        f = d[j];
        V(j, i) = f;
        g = e[j] + V(j, j) * f;
        for (k = j + 1; k <= i - 1; ++k) {
            g += V(k, j) * d[k];
            e[k] += V(k, j) * f;
        }
        e[j] = g;
    }
    f = 0.0;
    for (j = 0; j < i; ++j) {
        e[j] /= h;
        f += e[j] * d[j];
    }
    hh = f / (h + h);
    for (j = 0; j < i; ++j) e[j] -= hh * d[j];
    for (j = 0; j < i; ++j) { /* A -= u q^T + q u^T */
        f = d[j];
        g = e[j];
        for (k = j; k <= i - 1; ++k) V(k, j) -= (f * e[k] + g * d[k]);
        d[j] = V(i - 1, j);
        V(i, j) = 0.0;
    }
    d[i] = h;
}

/* tred2: the tridiagonal matrix in d (diagonal) and e (e[i] = T(i, i-1),
 * e[0] = 0), its orthogonal similarity in a. */
static void tred2(int n, double *a, int lda, double *d, double *e)
{
    int i, j, k;
    for (j = 0; j < n; ++j) d[j] = V(n - 1, j);
    for (i = n - 1; i > 0; --i) tred2_step(i, a, lda, d, e);
    for (i = 0; i < n - 1; ++i) { /* accumulate the transformations */
        const double h = d[i + 1];
        V(n - 1, i) = V(i, i);
        V(i, i) = 1.0;
        if (h != 0.0) {
            for (k = 0; k <= i; ++k) d[k] = V(k, i + 1) / h;
            for (j = 0; j <= i; ++j) {
                double g = 0.0;
                for (k = 0; k <= i; ++k) g += V(k, i + 1) * V(k, j);
                for (k = 0; k <= i; ++k) V(k, j) -= g * d[k];
            }
        }
        for (k = 0; k <= i; ++k) V(k, i + 1) = 0.0;
    }
    for (j = 0; j < n; ++j) {
        d[j] = V(n - 1, j);
        V(n - 1, j) = 0.0;
    }
    V(n - 1, n - 1) = 1.0;
    e[0] = 0.0;
}

/* One implicit QL step on the unreduced block l..m of the tridiagonal
 * matrix, its rotations applied to the columns of a; f accumulates the
 * shifts. */
static void tql2_step(int n, int l, int m, double *a, int lda, double *d, double *e, double *f)
{
    double g = d[l], p = (d[l + 1] - g) / (2.0 * e[l]), r = hypot(p, 1.0), h, dl1, el1;
    double c = 1.0, c2 = 1.0, c3 = 1.0, s = 0.0, s2 = 0.0;
    int i, k;
    if (p < 0) r = -r;
    d[l] = e[l] / (p + r);
    d[l + 1] = e[l] * (p + r);
    dl1 = d[l + 1];
    h = g - d[l];
    for (i = l + 2; i < n; ++i) d[i] -= h;
    *f += h;
    p = d[m];
    el1 = e[l + 1];
    for (i = m - 1; i >= l; --i) {
        c3 = c2;
        c2 = c;
        s2 = s;
        g = c * e[i];
        h = c * p;
        r = hypot(p, e[i]);
        e[i + 1] = s * r;
        s = e[i] / r;
        c = p / r;
        p = c * d[i] - s * g;
        d[i + 1] = h + s * (c * g + s * d[i]);
        for (k = 0; k < n; ++k) {
            h = V(k, i + 1);
            V(k, i + 1) = s * V(k, i) + c * h;
            V(k, i) = c * V(k, i) - s * h;
        }
    }
    p = -s * s2 * c3 * el1 * e[l] / dl1;
    e[l] = s * p;
    d[l] = c * p;
}

/* tql2: eigenvalues of the tridiagonal (d, e) into d, vectors into a.
 * Returns 0 when 30 n QL steps do not settle. */
static int tql2(int n, double *a, int lda, double *d, double *e)
{
    double f = 0.0, tst1 = 0.0;
    long steps = 0, limit = 30L * n;
    int i, l, m;
    for (i = 1; i < n; ++i) e[i - 1] = e[i];
    e[n - 1] = 0.0;
    for (l = 0; l < n; ++l) {
        if (fabs(d[l]) + fabs(e[l]) > tst1) tst1 = fabs(d[l]) + fabs(e[l]);
        for (m = l; m < n - 1; ++m)
            if (fabs(e[m]) <= DBL_EPSILON * tst1) break;
        if (m > l)
            do {
                if (++steps > limit) return 0;
                tql2_step(n, l, m, a, lda, d, e, &f);
            } while (fabs(e[l]) > DBL_EPSILON * tst1);
        d[l] += f;
        e[l] = 0.0;
    }
    return 1;
}

/* Ascending order, the vectors with their values (selection sort: n swaps). */
static void sort_ascending(int n, double *a, int lda, double *d)
{
    int i, j, k;
    for (i = 0; i < n - 1; ++i) {
        double p = d[i];
        k = i;
        for (j = i + 1; j < n; ++j)
            if (d[j] < p) { k = j; p = d[j]; }
        if (k != i) {
            d[k] = d[i];
            d[i] = p;
            for (j = 0; j < n; ++j) {
                p = V(j, i);
                V(j, i) = V(j, k);
                V(j, k) = p;
            }
        }
    }
}

int sf_kernel_sym_eig(int want_vectors, int n, double *a, int lda, double *w, double *work)
{
    int i, j;
    (void)want_vectors; /* the vectors come with the reduction; a is scratch otherwise */
    for (j = 0; j < n; ++j)
        for (i = 0; i <= j; ++i) {
            if (!isfinite(V(i, j))) return 0;
            V(j, i) = V(i, j); /* tred2 reads the lower triangle; dsyev 'U' gives the upper */
        }
    if (n == 1) {
        w[0] = V(0, 0);
        V(0, 0) = 1.0;
        return 1;
    }
    tred2(n, a, lda, w, work);
    if (!tql2(n, a, lda, w, work)) return 0;
    sort_ascending(n, a, lda, w);
    return 1;
}
