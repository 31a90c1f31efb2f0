/* projective_solve.c - the entry points of the projective refinement: the
 * workspace queries, the checks (the visibility mask's rules among them),
 * the solve and the probe for the tests. The problem itself (gauge,
 * callbacks) is in projective.c. */
#include "projective.h"
#include <math.h>

/* Fewest points an image i >= 1 must observe: 6 give 12 residuals for the
 * 11 degrees of freedom of its camera (a projective resection, DLT). */
#define SF_PROJ_MIN_POINTS_PER_IMAGE 6

/* Every entry of the mask is 0 or 1 (NULL: no mask). */
static int mask_values_valid(const unsigned char *visible, int m, int n)
{
    size_t k, nobs = (size_t)m * n;
    if (visible == NULL) return 1;
    for (k = 0; k < nobs; ++k)
        if (visible[k] > 1) return 0;
    return 1;
}

/* The rules of subsfm_refine_projective_solve_visible() for the mask (header). */
static subsfm_status check_visibility(const unsigned char *visible, int m, int n)
{
    int i, j;
    if (visible == NULL) return SUBSFM_OK;
    if (!mask_values_valid(visible, m, n)) return SUBSFM_ERR_BAD_OPTION;
    for (i = 1; i < m; ++i) {
        int seen = 0;
        for (j = 0; j < n; ++j) seen += visible[(size_t)i * n + j];
        if (seen < SF_PROJ_MIN_POINTS_PER_IMAGE) return SUBSFM_ERR_DEGENERATE;
    }
    for (j = 0; j < n; ++j) {
        int seen = 0;
        for (i = 0; i < m && seen < 2; ++i) seen += visible[(size_t)i * n + j];
        if (seen < 2) return SUBSFM_ERR_DEGENERATE; /* one ray: the point's depth is free */
    }
    if (2.0 * (double)sf_lm_obs_count(visible, m, n) < (double)sf_proj_camera_unknowns(m) + 3.0 * n)
        return SUBSFM_ERR_BAD_SIZE;
    return SUBSFM_OK;
}

subsfm_status subsfm_refine_projective_visible_workspace_size(size_t *size,
                                                              const unsigned char *visible, int m,
                                                              int n,
                                                              const subsfm_refine_options *opts)
{
    subsfm_refine_options o;
    subsfm_status st;
    sf_arena a;
    sf_proj_slices s;
    sf_lm_work w;
    sf_lm_loss loss;
    if (size == NULL) return SUBSFM_ERR_NULL_POINTER;
    st = sf_refine_read_options(&o, opts);
    if (st != SUBSFM_OK) return st;
    st = sf_lm_loss_init(&loss, o.loss, o.loss_scale_px);
    if (st != SUBSFM_OK) return st;
    st = sf_proj_check_sizes(m, n);
    if (st != SUBSFM_OK) return st;
    if (!mask_values_valid(visible, m, n)) return SUBSFM_ERR_BAD_OPTION;
    sf_arena_measure(&a);
    sf_proj_layout(&a, m, n, sf_lm_obs_count(visible, m, n), &s, &w);
    if (a.overflow) return SUBSFM_ERR_SIZE_OVERFLOW;
    *size = sf_arena_total(&a);
    return SUBSFM_OK;
}

subsfm_status subsfm_refine_projective_workspace_size(size_t *size, int m, int n,
                                                      const subsfm_refine_options *opts)
{
    return subsfm_refine_projective_visible_workspace_size(size, NULL, m, n, opts);
}

subsfm_status subsfm_refine_projective_solve(double *P_out, double *X_out, subsfm_refine_report *report,
                                             double *cost_history, const double *u, const double *P,
                                             const double *X, int m, int n,
                                             const subsfm_refine_options *opts, void *workspace,
                                             size_t workspace_size)
{
    /* the dense problem is the all-observed case */
    return subsfm_refine_projective_solve_visible(P_out, X_out, report, cost_history, u, NULL, P, X,
                                                  m, n, opts, workspace, workspace_size);
}

subsfm_status subsfm_refine_projective_solve_visible(double *P_out, double *X_out,
                                                     subsfm_refine_report *report,
                                                     double *cost_history, const double *u,
                                                     const unsigned char *visible, const double *P,
                                                     const double *X, int m, int n,
                                                     const subsfm_refine_options *opts,
                                                     void *workspace, size_t workspace_size)
{
    subsfm_refine_options o;
    subsfm_status st, run;
    sf_proj_slices sl;
    sf_lm_work w;
    sf_proj_ctx c;
    sf_lm_problem pb;
    sf_lm_loss loss;
    sf_lm_result res;
    int i, j, q;
    if (P_out == NULL || X_out == NULL || u == NULL || P == NULL || X == NULL || workspace == NULL)
        return SUBSFM_ERR_NULL_POINTER;
    st = sf_refine_read_options(&o, opts);
    if (st != SUBSFM_OK) return st;
    st = sf_lm_loss_init(&loss, o.loss, o.loss_scale_px);
    if (st != SUBSFM_OK) return st;
    st = sf_refine_check_report(report);
    if (st != SUBSFM_OK) return st;
    st = sf_proj_check_sizes(m, n);
    if (st != SUBSFM_OK) return st;
    /* the workspace depends on the mask's count: its values first */
    if (!mask_values_valid(visible, m, n)) return SUBSFM_ERR_BAD_OPTION;
    st = sf_proj_bind_workspace(&sl, &w, m, n, sf_lm_obs_count(visible, m, n), workspace,
                                workspace_size);
    if (st != SUBSFM_OK) return st;
    st = check_visibility(visible, m, n);
    if (st != SUBSFM_OK) return st;
    if (!sf_refine_observations_usable(u, visible, m, n) || !sf_all_finite(P, 12 * (size_t)m) ||
        !sf_all_finite(X, 4 * (size_t)n))
        return SUBSFM_ERR_NONFINITE;
    st = sf_refine_check_distinct_tracks(sl.order, u, visible, m, n, sf_proj_camera_unknowns(m));
    if (st != SUBSFM_OK) return st;
    st = sf_proj_setup(&c, &pb, &sl, &w, u, visible, P, X, m, n);
    if (st != SUBSFM_OK) return st;
    run = sf_lm_run(&res, cost_history, &pb, &loss, &o, &w);
    if (run < 0) return run;
    /* each P_i, X_j keeps its start norm, which may exceed DBL_MAX */
    for (i = 0; i < m; ++i)
        if (!sf_refine_fits_scaled(res.state + 12 * (size_t)i, 12, c.expP[i])) return SUBSFM_ERR_NONFINITE;
    for (j = 0; j < n; ++j)
        if (!sf_refine_fits_scaled(res.state + c.oX + 4 * (size_t)j, 4, c.expX[j])) return SUBSFM_ERR_NONFINITE;
    for (i = 0; i < m; ++i)
        for (q = 0; q < 12; ++q) P_out[12 * i + q] = ldexp(res.state[12 * (size_t)i + q], c.expP[i]);
    for (j = 0; j < n; ++j)
        for (q = 0; q < 4; ++q)
            X_out[(size_t)q * n + j] = ldexp(res.state[c.oX + 4 * (size_t)j + q], c.expX[j]);
    sf_refine_write_report(report, &res);
    return run;
}

/* ---- probe for the tests (refine.h) ------------------------------------------ */

subsfm_status sf_refine_projective_probe(double *r, double *J, int *n_unknowns, const double *delta,
                                         const double *u, const double *P, const double *X, int m,
                                         int n, void *ws, size_t ws_size)
{
    sf_proj_slices sl;
    sf_lm_work w;
    sf_proj_ctx c;
    sf_lm_problem pb;
    subsfm_status st;
    int i, j, a, b, nu;
    if (n_unknowns == NULL || u == NULL || P == NULL || X == NULL) return SUBSFM_ERR_NULL_POINTER;
    st = sf_proj_check_sizes(m, n);
    if (st != SUBSFM_OK) return st;
    nu = (int)sf_proj_camera_unknowns(m) + 3 * n;
    *n_unknowns = nu;
    if (r == NULL) return SUBSFM_OK;
    st = sf_proj_bind_workspace(&sl, &w, m, n, (size_t)m * n, ws, ws_size);
    if (st != SUBSFM_OK) return st;
    st = sf_proj_setup(&c, &pb, &sl, &w, u, NULL, P, X, m, n);
    if (st != SUBSFM_OK) return st;
    if (sf_proj_residuals(&c, w.state_a, w.r) != 0) return SUBSFM_ERR_POINT_AT_INFINITY;
    st = sf_proj_linearize(&c, w.state_a, w.Jc, w.Jp);
    if (st != SUBSFM_OK) return st;
    if (delta != NULL) {
        size_t k;
        sf_proj_retract(&c, w.state_b, w.state_a, delta, delta + pb.nc);
        for (k = 0; k < pb.state_len; ++k) w.state_a[k] = w.state_b[k];
        if (sf_proj_residuals(&c, w.state_a, w.r) != 0) return SUBSFM_ERR_POINT_AT_INFINITY;
        st = sf_proj_linearize(&c, w.state_a, w.Jc, w.Jp);
        if (st != SUBSFM_OK) return st;
    }
    if (J != NULL)
        for (i = 0; i < 2 * m * n * nu; ++i) J[i] = 0.0;
    /* from the engine's order (point by point) to the dense rows (image by image) */
    for (j = 0; j < n; ++j) {
        size_t k;
        for (k = sl.obs.first[j]; k < sl.obs.first[j + 1]; ++k) {
            size_t d = (size_t)sl.obs.cam[k] * n + j;
            const int *idx = c.cam_index + (size_t)sl.obs.cam[k] * NNZ_SLOTS;
            for (a = 0; a < 2; ++a) {
                double *row;
                r[2 * d + a] = w.r[2 * k + a];
                if (J == NULL) continue;
                row = J + (2 * d + a) * (size_t)nu;
                for (b = 0; b < NNZ_SLOTS; ++b)
                    if (idx[b] >= 0) row[idx[b]] += w.Jc[k * 2 * NNZ_SLOTS + (size_t)a * NNZ_SLOTS + b];
                for (b = 0; b < 3; ++b) row[pb.nc + 3 * j + b] = w.Jp[6 * k + 3 * a + b];
            }
        }
    }
    return SUBSFM_OK;
}
