/* sb_rotation.c - the rotation step (1) of paper 000: the rotation that best
 * aligns the de-translated frame-0 rays with frame i (orthogonal Procrustes),
 * and the polar factor it needs. */
#include "smallbase/sb_internal.h"
#include <math.h>
#include <string.h>

/* ---- Rotation step (1) ---------------------------------------------------------- */

static void mat3_inverse_transpose(double out[9], const double m[9], double det)
{
    /* cofactor matrix / det = (m^-1)^T */
    out[0] = (m[4] * m[8] - m[5] * m[7]) / det;
    out[1] = (m[5] * m[6] - m[3] * m[8]) / det;
    out[2] = (m[3] * m[7] - m[4] * m[6]) / det;
    out[3] = (m[2] * m[7] - m[1] * m[8]) / det;
    out[4] = (m[0] * m[8] - m[2] * m[6]) / det;
    out[5] = (m[1] * m[6] - m[0] * m[7]) / det;
    out[6] = (m[1] * m[5] - m[2] * m[4]) / det;
    out[7] = (m[2] * m[3] - m[0] * m[5]) / det;
    out[8] = (m[0] * m[4] - m[1] * m[3]) / det;
}

static double frob9(const double m[9])
{
    double s = 0.0;
    int i;
    for (i = 0; i < 9; ++i) s += m[i] * m[i];
    return sqrt(s);
}

subsfm_status sf_sb_polar_rotation(double R[9], const double M[9])
{
    /* Scaled Newton iteration X <- (g X + (g X)^-T) / 2 (Higham): quadratic
     * convergence to the orthogonal polar factor, which is the nearest rotation
     * when det M > 0. Cheaper than a 3x3 SVD; the SVD handles the rest. */
    double X[9], Y[9], det, scale = frob9(M);
    int it, i;
    if (!(scale > 0.0) || !isfinite(scale)) return SUBSFM_ERR_DEGENERATE;
    for (i = 0; i < 9; ++i) X[i] = M[i] / scale;
    det = sf_mat3_det(X);
    if (!(det > 1e-6)) return sf_nearest_rotation(R, M);
    for (it = 0; it < 30; ++it) {
        double g, diff = 0.0;
        int last = 0;
        det = sf_mat3_det(X);
        if (!(det > 0.0)) return sf_nearest_rotation(R, M);
        mat3_inverse_transpose(Y, X, det);
        g = sqrt(frob9(Y) / frob9(X));
        for (i = 0; i < 9; ++i) {
            double nx = 0.5 * (g * X[i] + Y[i] / g);
            diff += fabs(nx - X[i]);
            X[i] = nx;
        }
        if (last || diff < 1e-15) break;
        last = diff < 1e-8; /* quadratic convergence: one more step reaches rounding */
    }
    if (it == 30) return sf_nearest_rotation(R, M);
    for (i = 0; i < 9; ++i) R[i] = X[i];
    return SUBSFM_OK;
}

subsfm_status sf_sb_polar_rotation_from(double R[9], const double M[9], const double R0[9])
{
    /* Newton on SO(3) for max tr(R^T M) from R0: with X = R^T M, S = sym(X),
     * v = vee(X - X^T), the step R := R exp([w]) solves (tr(X) I - S) w = v
     * (the second-order model of tr(exp(-[w]) X)). Quadratic convergence; a
     * few steps when R0 is the previous iterate's rotation. Falls back to
     * sf_sb_polar_rotation when the model is not concave or the steps stall. */
    double Rc[9], X[9], E[9], Rn[9];
    int it, i;
    for (i = 0; i < 9; ++i) Rc[i] = R0[i];
    for (it = 0; it < 12; ++it) {
        double v[3], A[9], tr, det, w[3], inv[9], wn;
        sf_mat3_mul_at_b(X, Rc, M);
        tr = X[0] + X[4] + X[8];
        v[0] = X[7] - X[5];
        v[1] = X[2] - X[6];
        v[2] = X[3] - X[1];
        /* A = tr I - sym(X) */
        A[0] = tr - X[0]; A[4] = tr - X[4]; A[8] = tr - X[8];
        A[1] = A[3] = -0.5 * (X[1] + X[3]);
        A[2] = A[6] = -0.5 * (X[2] + X[6]);
        A[5] = A[7] = -0.5 * (X[5] + X[7]);
        det = sf_mat3_det(A);
        if (!(A[0] > 0.0) || !(A[0] * A[4] - A[1] * A[3] > 0.0) || !(det > 1e-12 * tr * tr * tr))
            return sf_sb_polar_rotation(R, M);
        mat3_inverse_transpose(inv, A, det); /* A symmetric: inverse = inverse^T */
        for (i = 0; i < 3; ++i) w[i] = inv[3 * i] * v[0] + inv[3 * i + 1] * v[1] + inv[3 * i + 2] * v[2];
        wn = sf_norm3(w);
        if (!isfinite(wn)) return sf_sb_polar_rotation(R, M);
        sf_rotation_exp(E, w);
        sf_mat3_mul(Rn, Rc, E);
        for (i = 0; i < 9; ++i) Rc[i] = Rn[i];
        if (wn < 1e-14) break;
    }
    if (it == 12) return sf_sb_polar_rotation(R, M);
    for (i = 0; i < 9; ++i) R[i] = Rc[i];
    return SUBSFM_OK;
}

subsfm_status sf_sb_rotation_step(double R[9], const double *x, int np, int frame, const double *T,
                                  const double *zeta)
{
    /* (1): R^i (x_p - T^i zeta_p) is parallel to x_p^i. Maximise
     * sum_p u_p^T R a_p = <R, sum_p u_p a_p^T> (orthogonal Procrustes). */
    double M[9] = { 0 };
    int p, a, b;
    const double *x0 = x, *xi = x + (size_t)frame * np * 2;
    for (p = 0; p < np; ++p) {
        double av[3] = { x0[2 * p], x0[2 * p + 1], 1.0 };
        double uv[3] = { xi[2 * p], xi[2 * p + 1], 1.0 };
        double na, nu;
        if (T != NULL)
            for (a = 0; a < 3; ++a) av[a] -= T[a] * zeta[p];
        na = sf_norm3(av);
        nu = sf_norm3(uv);
        if (!(na > 0.0)) continue;
        for (a = 0; a < 3; ++a)
            for (b = 0; b < 3; ++b) M[3 * a + b] += (uv[a] / nu) * (av[b] / na);
    }
    return sf_sb_polar_rotation(R, M);
}

subsfm_status sf_sb_rotation_step_weighted(double R[9], const double *x, int np, int frame,
                                           const double *T, const double *zeta, const double *w,
                                           const double *R_start)
{
    /* (1) with fixed weights: maximise sum_p w_p u_p^T R a_p (u_p, a_p not
     * normalised). Any positive weights give the exact rotation on exact data;
     * w_p = 1 / (|u_p| |x_p|) weighs like the unit rays of sf_sb_rotation_step
     * up to a factor 1 + O(tau) per point and needs no square root here. */
    double M[9] = { 0 };
    int p;
    const double *x0 = x, *xi = x + (size_t)frame * np * 2;
    for (p = 0; p < np; ++p) {
        double a0 = x0[2 * p], a1 = x0[2 * p + 1], a2 = 1.0;
        double u0 = w[p] * xi[2 * p], u1 = w[p] * xi[2 * p + 1], u2 = w[p];
        if (T != NULL) {
            a0 -= T[0] * zeta[p];
            a1 -= T[1] * zeta[p];
            a2 -= T[2] * zeta[p];
        }
        M[0] += u0 * a0; M[1] += u0 * a1; M[2] += u0 * a2;
        M[3] += u1 * a0; M[4] += u1 * a1; M[5] += u1 * a2;
        M[6] += u2 * a0; M[7] += u2 * a1; M[8] += u2 * a2;
    }
    return R_start != NULL ? sf_sb_polar_rotation_from(R, M, R_start) : sf_sb_polar_rotation(R, M);
}
