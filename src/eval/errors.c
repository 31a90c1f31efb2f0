/*
 * errors.c - the error measures of paper 000, section 4, and its outlier rule.
 *
 * The paper prints every measure as an acos of a normalised inner product.
 * acos(c) near c = 1 resolves angles only down to about sqrt(2 eps) = 2e-8 rad
 * (1e-6 degree), so each angle is computed here from atan2 of a sine part and
 * a cosine part instead; the values agree with the paper's wherever acos is
 * accurate.
 */
#include "eval/eval.h"
#include <math.h>

subsfm_status subsfm_rotation_error(double *err_deg, const double *R_true, const double *R_est)
{
    double M[9];
    if (!err_deg || !R_true || !R_est) return SUBSFM_ERR_NULL_POINTER;
    if (!sf_all_finite(R_true, 9) || !sf_all_finite(R_est, 9)) return SUBSFM_ERR_NONFINITE;
    /* acos((trace(R_true R_est^T) - 1) / 2), as atan2(|sin|, cos). */
    sf_mat3_mul_a_bt(M, R_true, R_est);
    *err_deg = SF_DEG_PER_RAD * sf_rotation_angle(M);
    return SUBSFM_OK;
}

subsfm_status subsfm_rotation_error_mean(double *mean_deg, const double *R_true,
                                         const double *R_est, int nf)
{
    double sum = 0.0, e;
    int i;
    if (!mean_deg || !R_true || !R_est) return SUBSFM_ERR_NULL_POINTER;
    if (nf < 2) return SUBSFM_ERR_BAD_SIZE;
    for (i = 1; i < nf; ++i) {
        subsfm_status st = subsfm_rotation_error(&e, R_true + 9 * (size_t)i, R_est + 9 * (size_t)i);
        if (st != SUBSFM_OK) return st;
        sum += e;
    }
    *mean_deg = sum / (double)(nf - 1);
    return SUBSFM_OK;
}

/* Largest |v_k|. */
static double max_abs(const double *v, size_t n)
{
    double m = 0.0;
    size_t k;
    for (k = 0; k < n; ++k)
        if (fabs(v[k]) > m) m = fabs(v[k]);
    return m;
}

/* |u - v| and |u + v| for u = a / |a| and v = b / |b|: for unit vectors at
 * angle t they are 2 sin(t/2) and 2 cos(t/2), both accurate to a few ulps for
 * every t. Each vector is first divided by its largest entry, so that its
 * norm neither overflows nor underflows. */
static void unit_difference_and_sum(double *dif, double *sum, const double *a,
                                    const double *b, size_t n)
{
    double sa = max_abs(a, n), sb = max_abs(b, n), na = 0.0, nb = 0.0, d = 0.0, s = 0.0;
    size_t k;
    for (k = 0; k < n; ++k) {
        na += (a[k] / sa) * (a[k] / sa);
        nb += (b[k] / sb) * (b[k] / sb);
    }
    na = sqrt(na);
    nb = sqrt(nb);
    for (k = 0; k < n; ++k) {
        double u = (a[k] / sa) / na, v = (b[k] / sb) / nb;
        d += (u - v) * (u - v);
        s += (u + v) * (u + v);
    }
    *dif = sqrt(d);
    *sum = sqrt(s);
}

/* Shared checks of the vector measures: SUBSFM_OK when both vectors are
 * usable. */
static subsfm_status check_vectors(const double *a, const double *b, size_t n)
{
    if (n < 1) return SUBSFM_ERR_BAD_SIZE;
    if (!sf_all_finite(a, n) || !sf_all_finite(b, n)) return SUBSFM_ERR_NONFINITE;
    if (max_abs(a, n) == 0.0 || max_abs(b, n) == 0.0) return SUBSFM_ERR_DEGENERATE;
    return SUBSFM_OK;
}

subsfm_status subsfm_vector_angle_error(double *err_deg, const double *v_true,
                                        const double *v_est, size_t n)
{
    double dif, sum;
    subsfm_status st;
    if (!err_deg || !v_true || !v_est) return SUBSFM_ERR_NULL_POINTER;
    st = check_vectors(v_true, v_est, n);
    if (st != SUBSFM_OK) return st;
    /* acos(a.b / (|a| |b|)) = 2 atan2(|u - v|, |u + v|). */
    unit_difference_and_sum(&dif, &sum, v_true, v_est, n);
    *err_deg = SF_DEG_PER_RAD * 2.0 * atan2(dif, sum);
    return SUBSFM_OK;
}

subsfm_status subsfm_translation_error(double *err_deg, const double *T_true,
                                       const double *T_est, int nf)
{
    if (!err_deg || !T_true || !T_est) return SUBSFM_ERR_NULL_POINTER;
    if (nf < 2) return SUBSFM_ERR_BAD_SIZE;
    /* Frame 0 (T = 0) is left out: the stacked T^1..T^{nf-1}. */
    return subsfm_vector_angle_error(err_deg, T_true + 3, T_est + 3, 3 * ((size_t)nf - 1));
}

subsfm_status subsfm_depth_error(double *err_deg, const double *Z_true, const double *Z_est,
                                 int np)
{
    if (!err_deg || !Z_true || !Z_est) return SUBSFM_ERR_NULL_POINTER;
    if (np < 1) return SUBSFM_ERR_BAD_SIZE;
    return subsfm_vector_angle_error(err_deg, Z_true, Z_est, (size_t)np);
}

subsfm_status subsfm_normal_error(double *err_deg, const double *n_true, const double *n_est)
{
    double dif, sum;
    subsfm_status st;
    if (!err_deg || !n_true || !n_est) return SUBSFM_ERR_NULL_POINTER;
    st = check_vectors(n_true, n_est, 3);
    if (st != SUBSFM_OK) return st;
    /* A plane has two unit normals: the angle between the lines is
     * min(t, 180 - t), and 180 - t = 2 atan2(|u + v|, |u - v|). */
    unit_difference_and_sum(&dif, &sum, n_true, n_est, 3);
    *err_deg = SF_DEG_PER_RAD * 2.0 * atan2(fmin(dif, sum), fmax(dif, sum));
    return SUBSFM_OK;
}

/* mean + k_sigma * std of the finite entries of column k of errors (the
 * standard deviation with divisor n, two passes for accuracy). The entries are
 * divided by their largest magnitude first, so that errors near DBL_MAX
 * neither overflow the sums nor turn the limit into NaN; a limit that
 * overflows is +Inf, which no finite error exceeds. With no finite entry every
 * trial is an outlier at k anyway and the value does not matter. */
static double outlier_limit(const double *errors, int ntrials, int nparams, int k,
                            double k_sigma)
{
    double sum = 0.0, ss = 0.0, mean, scale = 0.0;
    int t, n = 0;
    for (t = 0; t < ntrials; ++t) {
        double e = errors[(size_t)t * (size_t)nparams + (size_t)k];
        if (isfinite(e) && fabs(e) > scale) scale = fabs(e);
    }
    for (t = 0; t < ntrials; ++t) {
        double e = errors[(size_t)t * (size_t)nparams + (size_t)k];
        if (isfinite(e)) { sum += scale > 0.0 ? e / scale : 0.0; ++n; }
    }
    if (n == 0 || scale == 0.0) return 0.0;
    mean = sum / n;
    for (t = 0; t < ntrials; ++t) {
        double e = errors[(size_t)t * (size_t)nparams + (size_t)k];
        if (isfinite(e)) ss += (e / scale - mean) * (e / scale - mean);
    }
    return scale * (mean + k_sigma * sqrt(ss / n));
}

subsfm_status subsfm_outliers(int *is_outlier, int *n_outliers, const double *errors,
                              int ntrials, int nparams, double k_sigma)
{
    double limit[SUBSFM_OUTLIERS_MAX_PARAMS];
    int t, k, count = 0, overflow = 0;
    if (!n_outliers || !errors) return SUBSFM_ERR_NULL_POINTER;
    if (ntrials < 1 || nparams < 1 || nparams > SUBSFM_OUTLIERS_MAX_PARAMS)
        return SUBSFM_ERR_BAD_SIZE;
    sf_size_mul3((size_t)ntrials, (size_t)nparams, sizeof(double), &overflow);
    if (overflow) return SUBSFM_ERR_SIZE_OVERFLOW;
    if (!isfinite(k_sigma) || k_sigma < 0.0) return SUBSFM_ERR_BAD_OPTION;

    /* Section 4.1: an outlier's error in some parameter exceeds the mean error
     * by k_sigma standard deviations. */
    for (k = 0; k < nparams; ++k) limit[k] = outlier_limit(errors, ntrials, nparams, k, k_sigma);
    for (t = 0; t < ntrials; ++t) {
        int out = 0;
        for (k = 0; k < nparams; ++k) {
            double e = errors[(size_t)t * (size_t)nparams + (size_t)k];
            if (!isfinite(e) || e > limit[k]) out = 1;
        }
        if (is_outlier) is_outlier[t] = out;
        count += out;
    }
    *n_outliers = count;
    return SUBSFM_OK;
}
