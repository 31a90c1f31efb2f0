/* mat3.c - n-vectors, 3-vectors, 3x3 matrices (row-major) and rotations. */
#include "core.h"
#include "linalg.h"
#include <math.h>

double sf_dot(const double *a, const double *b, size_t n)
{
    double s = 0.0;
    size_t k;
    for (k = 0; k < n; ++k) s += a[k] * b[k];
    return s;
}

double sf_norm(const double *v, size_t n) { return sqrt(sf_dot(v, v, n)); }

double sf_dot3(const double a[3], const double b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

double sf_norm3(const double a[3]) { return sqrt(sf_dot3(a, a)); }

void sf_cross3(double out[3], const double a[3], const double b[3])
{
    double c0 = a[1] * b[2] - a[2] * b[1];
    double c1 = a[2] * b[0] - a[0] * b[2];
    double c2 = a[0] * b[1] - a[1] * b[0];
    out[0] = c0; out[1] = c1; out[2] = c2;
}

void sf_mat3_identity(double m[9])
{
    int i;
    for (i = 0; i < 9; ++i) m[i] = (i % 4 == 0) ? 1.0 : 0.0;
}

void sf_mat3_mul(double out[9], const double a[9], const double b[9])
{
    double t[9];
    int i, j;
    for (i = 0; i < 3; ++i)
        for (j = 0; j < 3; ++j)
            t[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
    for (i = 0; i < 9; ++i) out[i] = t[i];
}

void sf_mat3_mul_at_b(double out[9], const double a[9], const double b[9])
{
    double t[9];
    int i, j;
    for (i = 0; i < 3; ++i)
        for (j = 0; j < 3; ++j)
            t[3 * i + j] = a[i] * b[j] + a[3 + i] * b[3 + j] + a[6 + i] * b[6 + j];
    for (i = 0; i < 9; ++i) out[i] = t[i];
}

void sf_mat3_mul_a_bt(double out[9], const double a[9], const double b[9])
{
    double t[9];
    int i, j;
    for (i = 0; i < 3; ++i)
        for (j = 0; j < 3; ++j)
            t[3 * i + j] = a[3 * i] * b[3 * j] + a[3 * i + 1] * b[3 * j + 1] + a[3 * i + 2] * b[3 * j + 2];
    for (i = 0; i < 9; ++i) out[i] = t[i];
}

void sf_mat3_apply(double out[3], const double m[9], const double v[3])
{
    double t0 = m[0] * v[0] + m[1] * v[1] + m[2] * v[2];
    double t1 = m[3] * v[0] + m[4] * v[1] + m[5] * v[2];
    double t2 = m[6] * v[0] + m[7] * v[1] + m[8] * v[2];
    out[0] = t0; out[1] = t1; out[2] = t2;
}

void sf_mat3_apply_t(double out[3], const double m[9], const double v[3])
{
    double t0 = m[0] * v[0] + m[3] * v[1] + m[6] * v[2];
    double t1 = m[1] * v[0] + m[4] * v[1] + m[7] * v[2];
    double t2 = m[2] * v[0] + m[5] * v[1] + m[8] * v[2];
    out[0] = t0; out[1] = t1; out[2] = t2;
}

double sf_mat3_det(const double m[9])
{
    return m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6]) +
           m[2] * (m[3] * m[7] - m[4] * m[6]);
}

void sf_rotation_exp(double R[9], const double w[3])
{
    double theta = sf_norm3(w);
    double a, b; /* sin(t)/t and (1 - cos(t))/t^2, by series near 0 */
    double K[9], K2[9];
    int i;
    if (theta < 1e-4) {
        double t2 = theta * theta;
        a = 1.0 - t2 / 6.0 + t2 * t2 / 120.0;
        b = 0.5 - t2 / 24.0 + t2 * t2 / 720.0;
    } else {
        a = sin(theta) / theta;
        b = (1.0 - cos(theta)) / (theta * theta);
    }
    K[0] = 0.0;   K[1] = -w[2]; K[2] = w[1];
    K[3] = w[2];  K[4] = 0.0;   K[5] = -w[0];
    K[6] = -w[1]; K[7] = w[0];  K[8] = 0.0;
    sf_mat3_mul(K2, K, K);
    sf_mat3_identity(R);
    for (i = 0; i < 9; ++i) R[i] += a * K[i] + b * K2[i];
}

double sf_rotation_angle(const double R[9])
{
    double s[3] = { 0.5 * (R[7] - R[5]), 0.5 * (R[2] - R[6]), 0.5 * (R[3] - R[1]) };
    double c = 0.5 * (R[0] + R[4] + R[8] - 1.0);
    return atan2(sf_norm3(s), c);
}

void sf_rotation_log(double w[3], const double R[9])
{
    double s[3] = { 0.5 * (R[7] - R[5]), 0.5 * (R[2] - R[6]), 0.5 * (R[3] - R[1]) };
    double sin_t = sf_norm3(s);
    double cos_t = 0.5 * (R[0] + R[4] + R[8] - 1.0);
    double theta = atan2(sin_t, cos_t);
    int i;
    if (cos_t > -0.7) {
        /* sin(theta)/theta is well conditioned away from pi. */
        double f = (theta < 1e-8) ? 1.0 + theta * theta / 6.0 : theta / sin_t;
        for (i = 0; i < 3; ++i) w[i] = f * s[i];
        return;
    }
    {
        /* Near pi: R + R^T = 2 cos I + 2 (1 - cos) n n^T; take the largest column. */
        double B[9], best = -1.0, n[3], len;
        int k = 0, j;
        for (i = 0; i < 3; ++i)
            for (j = 0; j < 3; ++j)
                B[3 * i + j] = 0.5 * (R[3 * i + j] + R[3 * j + i]) - (i == j ? cos_t : 0.0);
        for (j = 0; j < 3; ++j)
            if (B[4 * j] > best) { best = B[4 * j]; k = j; }
        for (i = 0; i < 3; ++i) n[i] = B[3 * i + k];
        len = sf_norm3(n);
        for (i = 0; i < 3; ++i) n[i] /= len;
        if (sf_dot3(n, s) < 0.0)
            for (i = 0; i < 3; ++i) n[i] = -n[i];
        for (i = 0; i < 3; ++i) w[i] = theta * n[i];
    }
}

subsfm_status sf_nearest_rotation(double R[9], const double M[9])
{
    /* The buffer read column-major is M^T; the polar factor of M^T is the
     * transpose of that of M, so read back row-major it is the answer. */
    double a[9], s[3], u[9], vt[9], work[64], d;
    double ud[9];
    int i, j, k;
    subsfm_status st;
    for (i = 0; i < 9; ++i) a[i] = M[i];
    st = sf_svd('A', 'A', 3, 3, a, 3, s, u, 3, vt, 3, work, sizeof work / sizeof work[0]);
    if (st != SUBSFM_OK) return st;
    /* column-major: Q = U diag(1, 1, d) V^T with d = det(U V^T) */
    {
        double uc[9], vc[9];
        for (i = 0; i < 9; ++i) { uc[i] = u[i]; vc[i] = vt[i]; }
        /* det of column-major equals det of its transpose */
        d = sf_mat3_det(uc) * sf_mat3_det(vc);
    }
    for (i = 0; i < 9; ++i) ud[i] = u[i];
    if (d < 0.0)
        for (i = 0; i < 3; ++i) ud[6 + i] = -ud[6 + i]; /* third column of U */
    for (i = 0; i < 3; ++i)
        for (j = 0; j < 3; ++j) {
            double acc = 0.0;
            for (k = 0; k < 3; ++k) acc += ud[k * 3 + i] * vt[j * 3 + k];
            R[j * 3 + i] = acc; /* column-major element (i, j) */
        }
    return SUBSFM_OK;
}
