/*
 * residual.c - the re-projection residual of a calibrated solution under the
 * camera model of paper 000, equation (1): lambda x^i = R^i (x - T^i / Z).
 * The figure subsfm_sb_report.residual reports, computed for any (R, T, Z),
 * e.g. a refined one, so that every caller measures a solution the same way.
 */
#include "eval/eval.h"
#include <math.h>
#include <stdint.h>

/* The rules on a mask: every entry 0 or 1, frame 0 observes every point. */
static subsfm_status check_mask(const unsigned char *visible, int nf, int np)
{
    size_t k, n = (size_t)nf * (size_t)np;
    if (!visible) return SUBSFM_OK;
    for (k = 0; k < n; ++k) {
        if (visible[k] > 1) return SUBSFM_ERR_BAD_OPTION;
        if (k < (size_t)np && visible[k] != 1) return SUBSFM_ERR_BAD_OPTION;
    }
    return SUBSFM_OK;
}

/* Finite x over the observed entries, finite R, T and Z, every depth > 0. */
static subsfm_status check_values(const double *x, const unsigned char *visible,
                                  const double *R, const double *T, const double *Z, int nf,
                                  int np)
{
    size_t k, n = (size_t)nf * (size_t)np;
    int p;
    for (k = 0; k < n; ++k)
        if ((!visible || visible[k]) && !sf_all_finite(x + 2 * k, 2)) return SUBSFM_ERR_NONFINITE;
    if (!sf_all_finite(R, 9 * (size_t)nf) || !sf_all_finite(T, 3 * (size_t)nf) ||
        !sf_all_finite(Z, (size_t)np))
        return SUBSFM_ERR_NONFINITE;
    for (p = 0; p < np; ++p)
        if (!(Z[p] > 0.0)) return SUBSFM_ERR_POINT_AT_INFINITY;
    return SUBSFM_OK;
}

/* Squared image distance between x^i_p and the projection of point p, whose
 * frame-0 ray is x0 and depth Z: R^i (x0 - T^i / Z) (equation (1)). -1 for a
 * point on or behind camera i's image plane. */
static double squared_error(const double x0[2], const double xi[2], const double Ri[9],
                            const double Ti[3], double Z)
{
    double v[3] = { x0[0] - Ti[0] / Z, x0[1] - Ti[1] / Z, 1.0 - Ti[2] / Z }, w[3], ex, ey;
    sf_mat3_apply(w, Ri, v);
    if (!(w[2] > 0.0)) return -1.0;
    ex = w[0] / w[2] - xi[0];
    ey = w[1] / w[2] - xi[1];
    return ex * ex + ey * ey;
}

subsfm_status subsfm_reprojection_rms(double *rms, const double *x, const unsigned char *visible,
                                      const double *R, const double *T, const double *Z, int nf,
                                      int np)
{
    double sum = 0.0;
    size_t count = 0;
    subsfm_status st;
    int i, p;
    if (!rms || !x || !R || !T || !Z) return SUBSFM_ERR_NULL_POINTER;
    if (nf < 2 || np < 1) return SUBSFM_ERR_BAD_SIZE;
    if ((size_t)nf > SIZE_MAX / (2 * sizeof(double)) / (size_t)np) return SUBSFM_ERR_SIZE_OVERFLOW;
    st = check_mask(visible, nf, np);
    if (st == SUBSFM_OK) st = check_values(x, visible, R, T, Z, nf, np);
    if (st != SUBSFM_OK) return st;
    for (i = 1; i < nf; ++i) {
        const double *xi = x + (size_t)i * (size_t)np * 2;
        for (p = 0; p < np; ++p) {
            double e;
            if (visible && !visible[(size_t)i * (size_t)np + (size_t)p]) continue;
            e = squared_error(x + 2 * p, xi + 2 * p, R + 9 * (size_t)i, T + 3 * (size_t)i, Z[p]);
            if (e < 0.0) return SUBSFM_ERR_POINT_AT_INFINITY;
            sum += e;
            ++count;
        }
    }
    if (count == 0) return SUBSFM_ERR_BAD_SIZE;
    *rms = sqrt(sum / (double)count);
    return SUBSFM_OK;
}
