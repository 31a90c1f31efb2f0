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

/* ---- The few largest eigenpairs (sf_kernel_sym_eig_top) ------------------
 * Householder tridiagonalisation as above without forming Q (the reflector
 * of step i stays in column i above the diagonal, its h in d[i], the
 * diagonal of T on the diagonal of a), then bisection on Sturm counts for
 * each wanted eigenvalue, inverse iteration on T - lambda I for each wanted
 * vector (re-orthogonalised against the vectors of close eigenvalues, as
 * LAPACK dstein does), and Q applied to those vectors: O(4/3 n^3) for the
 * reduction and O(n^2) per vector instead of the QL iteration's O(6 n^3)
 * rotations of all n vectors. */

/* The number of eigenvalues of the tridiagonal (d, e: e[i] = T(i, i-1)) below x. */
static int sturm_count(int n, const double *d, const double *e, double x, double pivmin)
{
    double q = d[0] - x;
    int i, count = 0;
    if (fabs(q) < pivmin) q = -pivmin;
    if (q < 0.0) ++count;
    for (i = 1; i < n; ++i) {
        q = d[i] - x - e[i] * e[i] / q;
        if (fabs(q) < pivmin) q = -pivmin;
        if (q < 0.0) ++count;
    }
    return count;
}

/* The k-th smallest eigenvalue (k = 0 .. n-1) of the tridiagonal by bisection
 * in the Gershgorin interval [lo, hi], to the bits of the interval. */
static double bisect_eigenvalue(int n, const double *d, const double *e, int k, double lo, double hi, double pivmin)
{
    int it;
    for (it = 0; it < 200; ++it) {
        const double mid = 0.5 * (lo + hi);
        if (!(mid > lo && mid < hi)) break;
        if (sturm_count(n, d, e, mid, pivmin) > k) hi = mid;
        else lo = mid;
    }
    return 0.5 * (lo + hi);
}

/* z := (T - lambda I)^-1 z by Gaussian elimination with partial pivoting of
 * the tridiagonal (LAPACK dlagtf / dlagts, without the perturbation logic: a
 * zero pivot becomes eps |T|). w holds 5 n doubles. */
static void tridiagonal_shifted_solve(int n, const double *d, const double *e, double lambda, double tiny,
                                      double *z, double *w)
{
    double *a = w, *b = w + n, *c = w + 2 * n, *f = w + 3 * n, *piv = w + 4 * n;
    int i;
    /* rows: sub (i, i-1) = e[i], diag d[i] - lambda, super (i, i+1) = e[i+1];
     * elimination keeps u (diag a), v (first super b), w (second super c) */
    for (i = 0; i < n; ++i) {
        a[i] = d[i] - lambda;
        b[i] = i + 1 < n ? e[i + 1] : 0.0;
        c[i] = 0.0;
    }
    for (i = 0; i + 1 < n; ++i) {
        const double sub = e[i + 1];
        if (fabs(a[i]) >= fabs(sub)) {
            double mult;
            if (a[i] == 0.0) a[i] = tiny;
            mult = sub / a[i];
            f[i] = mult;
            piv[i] = 0.0;
            a[i + 1] -= mult * b[i];
            /* row i+1's second super stays 0 */
        } else {
            /* swap rows i and i+1 */
            const double mult = a[i] / sub, ai1 = a[i + 1], bi1 = b[i + 1];
            f[i] = mult;
            piv[i] = 1.0;
            a[i] = sub;
            a[i + 1] = b[i] - mult * ai1;
            b[i] = ai1;
            c[i] = bi1;
            b[i + 1] = -mult * bi1;
        }
    }
    if (a[n - 1] == 0.0) a[n - 1] = tiny;
    for (i = 0; i + 1 < n; ++i) { /* forward: L^-1 P z */
        if (piv[i] != 0.0) {
            const double t = z[i];
            z[i] = z[i + 1];
            z[i + 1] = t - f[i] * z[i];
        } else {
            z[i + 1] -= f[i] * z[i];
        }
    }
    for (i = n - 1; i >= 0; --i) { /* back: U^-1 z */
        double v = z[i];
        if (i + 1 < n) v -= b[i] * z[i + 1];
        if (i + 2 < n) v -= c[i] * z[i + 2];
        z[i] = v / (a[i] == 0.0 ? tiny : a[i]);
    }
}

/* The unit eigenvector z of the tridiagonal for lambda by inverse iteration,
 * orthogonal to the `done` vectors Zc (columns of ldz) whose eigenvalues lie
 * within ortol of lambda. w holds 5 n doubles. */
static void tridiagonal_eigenvector(int n, const double *d, const double *e, double lambda, double tiny,
                                    double ortol, const double *wdone, const double *Zc, int ldz, int done,
                                    double *z, double *w)
{
    int i, it, q;
    for (i = 0; i < n; ++i) z[i] = 1.0 / sqrt((double)n) * (1.0 + 0.1 * (double)((i * 7 + 3) % 11) / 11.0);
    for (it = 0; it < 4; ++it) {
        double norm = 0.0;
        tridiagonal_shifted_solve(n, d, e, lambda, tiny, z, w);
        for (q = 0; q < done; ++q) {
            const double *v = Zc + (size_t)q * ldz;
            double s = 0.0;
            if (!(fabs(wdone[q] - lambda) <= ortol)) continue;
            for (i = 0; i < n; ++i) s += v[i] * z[i];
            for (i = 0; i < n; ++i) z[i] -= s * v[i];
        }
        for (i = 0; i < n; ++i) norm += z[i] * z[i];
        norm = sqrt(norm);
        if (!(norm > 0.0) || !isfinite(norm)) {
            for (i = 0; i < n; ++i) z[i] = (i == it % n) ? 1.0 : 0.0;
            continue;
        }
        for (i = 0; i < n; ++i) z[i] /= norm;
    }
}

/* z := Q z, Q = P_{n-1} ... P_1 of the reduction (apply P_1 first). */
static void apply_reflectors(int n, const double *a, int lda, const double *h, double *z)
{
    int i, k;
    for (i = 1; i < n; ++i) {
        double g = 0.0;
        if (h[i] == 0.0) continue;
        for (k = 0; k < i; ++k) g += V(k, i) * z[k];
        g /= h[i];
        for (k = 0; k < i; ++k) z[k] -= g * V(k, i);
    }
}

int sf_kernel_sym_eig_top(int n, int count, int nvec, double *a, int lda, double *w, double *z, int ldz,
                          double *work)
{
    double *h = work, *e = work + n, *dd = work + 2 * n, *scr = work + 3 * n;
    double lo = 0.0, hi = 0.0, tnorm = 0.0, pivmin, tiny, ortol;
    int i, j, k;
    for (j = 0; j < n; ++j)
        for (i = 0; i <= j; ++i) {
            if (!isfinite(V(i, j))) return 0;
            V(j, i) = V(i, j);
        }
    if (n == 1) {
        w[0] = V(0, 0);
        if (nvec > 0) z[0] = 1.0;
        return 1;
    }
    for (j = 0; j < n; ++j) h[j] = V(n - 1, j);
    for (i = n - 1; i > 0; --i) tred2_step(i, a, lda, h, e);
    e[0] = 0.0;
    for (i = 0; i < n; ++i) dd[i] = V(i, i);
    for (i = 0; i < n; ++i) { /* Gershgorin */
        const double r = fabs(e[i]) + (i + 1 < n ? fabs(e[i + 1]) : 0.0);
        if (i == 0 || dd[i] - r < lo) lo = dd[i] - r;
        if (i == 0 || dd[i] + r > hi) hi = dd[i] + r;
        if (fabs(dd[i]) + r > tnorm) tnorm = fabs(dd[i]) + r;
    }
    if (!(tnorm > 0.0)) tnorm = 1.0;
    pivmin = DBL_MIN / DBL_EPSILON * (tnorm > 1.0 ? tnorm : 1.0);
    tiny = DBL_EPSILON * tnorm;
    ortol = 1e-3 * tnorm;
    lo -= 2.0 * DBL_EPSILON * tnorm + pivmin;
    hi += 2.0 * DBL_EPSILON * tnorm + pivmin;
    /* ascending: w[0] the count-th largest, w[count - 1] the largest */
    for (k = 0; k < count; ++k) w[k] = bisect_eigenvalue(n, dd, e, n - count + k, lo, hi, pivmin);
    /* vectors of the nvec largest, largest first (columns count - 1 - q) */
    for (k = 0; k < nvec; ++k) {
        const int col = count - 1 - k;
        double *zc = z + (size_t)col * ldz;
        tridiagonal_eigenvector(n, dd, e, w[col], tiny, ortol, w + col + 1, z + (size_t)(col + 1) * ldz, ldz, k, zc,
                                scr);
    }
    for (k = 0; k < nvec; ++k) apply_reflectors(n, a, lda, h, z + (size_t)(count - 1 - k) * ldz);
    return 1;
}
