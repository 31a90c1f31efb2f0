/* sb_solve.c - subsfm_sb_solve, the small-baseline driver (Algorithm 1 of
 * paper 000 with a per-method translation/depth step and the choice of the
 * motion type). It reads as
 *     validate -> layout -> first factorization (or rotation only) ->
 *     choose the motion (sb_select.c) or solve the forced one ->
 *     far points -> outputs;
 * the rooms it calls are listed in sb_driver.h. */
#include "smallbase/sb_driver.h"
#include "smallbase/sb_select.h"
#include "smallbase/sb_tracks.h"
#include <math.h>
#include <stddef.h>
#include <string.h>

/* SUBSFM_ROTATION_ONLY when s1 is below this multiple of noise_sigma e. */
#define SB_ROTATION_ONLY_FACTOR 2.0

/* The published layouts of subsfm_sb_report: 0.1.0 (ends with noise_level),
 * far_points appended, the default solve's fields appended, inliers and
 * hypotheses appended, data_noise_level and misfit appended, answer_motion appended (the current
 * one). The layout before answer_motion ends at its offset where doubles align
 * to 4 (i386); where they align to 8 (x86-64) answer_motion took the tail
 * padding after misfit and the size did not change. */
static const size_t sb_report_layouts[6] = { SF_SB_REPORT_FIRST_SIZE, offsetof(subsfm_sb_report, stages),
                                             offsetof(subsfm_sb_report, inliers),
                                             offsetof(subsfm_sb_report, data_noise_level),
                                             offsetof(subsfm_sb_report, answer_motion),
                                             sizeof(subsfm_sb_report) };

subsfm_status sf_sb_check_report_size(const subsfm_sb_report *rep)
{
    return sf_struct_check_layouts(rep, sb_report_layouts, 6);
}

void sf_sb_write_report(subsfm_sb_report *rep, const subsfm_sb_report *full)
{
    subsfm_sb_report r = *full;
    if (r.answer_motion == 0) r.answer_motion = r.motion;   /* the paper's paths: one model */
    if (rep != NULL) (void)sf_struct_write_layouts(rep, &r, sb_report_layouts, 6);
}

/* Every argument but the data and the workspace, before anything is computed. */
static subsfm_status validate(sb_problem *pb, const double *R, const double *T, const double *Z,
                              const subsfm_sb_report *report, const double *x, int nf, int np,
                              const subsfm_sb_options *opts)
{
    subsfm_status st;
    if (R == NULL || T == NULL || Z == NULL || x == NULL) return SUBSFM_ERR_NULL_POINTER;
    st = sf_sb_adopt_options(&pb->o, opts);
    if (st != SUBSFM_OK) return st;
    if (report != NULL && sf_sb_check_report_size(report) != SUBSFM_OK) return SUBSFM_ERR_BAD_STRUCT_SIZE;
    st = sf_sb_check_options(&pb->o);
    if (st != SUBSFM_OK) return st;
    return sf_sb_check_sizes(nf, np, &pb->o);
}

/* The frame-0 data every step uses: xs, ys, the rotation step's ray weights
 * 1 / (|x_p^i| |x_p|), and the Householder QR of Psi (3). */
static subsfm_status frame0_data(sb_problem *pb)
{
    sb_work *w = &pb->w;
    const double *x = pb->x;
    const int np = pb->np;
    size_t lwork = 0;
    int i, p;
    subsfm_status st;
    for (p = 0; p < np; ++p) { w->xs[p] = x[2 * p]; w->ys[p] = x[2 * p + 1]; }
    for (i = 0; i < pb->nf; ++i)
        for (p = 0; p < np; ++p) {
            const double *u = x + ((size_t)i * np + p) * 2;
            double nu = sqrt(u[0] * u[0] + u[1] * u[1] + 1.0);
            double n0 = sqrt(x[2 * p] * x[2 * p] + x[2 * p + 1] * x[2 * p + 1] + 1.0);
            w->ray_weight[(size_t)i * np + p] = 1.0 / (nu * n0);
        }
    st = sf_sb_annihilator_lwork(np, &lwork);
    if (st != SUBSFM_OK) return st;
    return sf_sb_annihilator_factor(w->qr, w->qtau, w->q1, w->xs, w->ys, np, w->scratch, lwork);
}

/* The first factorization, at the starting rotations (R_init, or the T = 0
 * step): the rotation-only test and the first guess of the motion type. */
static subsfm_status first_factorization(sb_problem *pb)
{
    if (pb->R_init != NULL) {
        memcpy(pb->w.R, pb->R_init, sizeof(double) * 9 * (size_t)pb->nf);
        sf_mat3_identity(pb->w.R);
    } else {
        subsfm_status st = sf_sb_rotations(pb, 0);
        if (st != SUBSFM_OK) return st;
    }
    return sf_sb_factor_current(pb, 0);
}

/* 1 when s1 of H D W at the start rises above the noise (2 noise_sigma e,
 * or 1e-10 without noise_sigma): the translation is measurable. */
static int translation_measurable(const sb_problem *pb)
{
    double edge = sqrt(2.0 * pb->np - 3.0) + sqrt((double)pb->n);
    double limit = pb->o.noise_sigma > 0.0 ? SB_ROTATION_ONLY_FACTOR * pb->o.noise_sigma * edge : 1e-10;
    return pb->w.s[0] > limit;
}

/* Translation not measurable: the T = 0 rotations (from the data, even when
 * R_init was given), T = 0, Z = 1, and the report of SUBSFM_ROTATION_ONLY. */
static subsfm_status rotation_only_result(double *R, double *T, double *Z, subsfm_sb_report *report,
                                          sb_problem *pb)
{
    const int np = pb->np, nf = pb->nf;
    subsfm_sb_report rep;
    int i, p;
    subsfm_status st = sf_sb_rotations(pb, 0);
    if (st != SUBSFM_OK) return st;
    memcpy(R, pb->w.R, sizeof(double) * 9 * (size_t)nf);
    memset(T, 0, sizeof(double) * 3 * (size_t)nf);
    for (p = 0; p < np; ++p) Z[p] = 1.0;
    subsfm_sb_report_init(&rep);
    rep.motion = SUBSFM_MOTION_ROTATION;
    rep.method = pb->o.method;
    for (i = 0; i < 3 && i < pb->kmin; ++i) rep.singular_values[i] = pb->w.s[i];
    rep.noise_level = pb->o.noise_sigma;
    rep.inliers = np;
    for (p = 0; p < np; ++p) pb->w.zeta[p] = 1.0;
    memset(pb->w.T, 0, sizeof(double) * 3 * (size_t)pb->n);
    rep.residual = sf_sb_reprojection_rms(pb->x, np, nf, pb->w.R, pb->w.T, pb->w.zeta);
    sf_sb_write_report(report, &rep);
    return SUBSFM_ROTATION_ONLY;
}

/* RMS over frames 1..nf-1 of the image distance of point p under (1), as
 * sf_sb_reprojection_rms for one point (behind a camera: 1e3). */
static double point_reprojection_rms(const double *x, int np, int nf, const double *R, const double *T,
                                     double zeta_p, int p)
{
    double sum = 0.0;
    int i, a;
    for (i = 1; i < nf; ++i) {
        const double *u = x + ((size_t)i * np + p) * 2, *Ti = T + 3 * (i - 1);
        double v[3] = { x[2 * p], x[2 * p + 1], 1.0 }, w[3];
        for (a = 0; a < 3; ++a) v[a] -= Ti[a] * zeta_p;
        sf_mat3_apply(w, R + 9 * i, v);
        if (!(w[2] > 0.0)) { sum += 1e6; continue; }
        sum += (w[0] / w[2] - u[0]) * (w[0] / w[2] - u[0]) + (w[1] / w[2] - u[1]) * (w[1] / w[2] - u[1]);
    }
    return sqrt(sum / (nf - 1));
}

/* 1 when point p (frame-0 ray x_p, inverse depth zeta_p) has a positive
 * depth in every frame under (1): (R^i (x_p - T^i zeta_p))_z > 0. */
static int in_front_of_cameras(const double *x, int nf, const double *R, const double *T, double zeta_p, int p)
{
    int i, a;
    for (i = 1; i < nf; ++i) {
        double v[3] = { x[2 * p], x[2 * p + 1], 1.0 }, w[3];
        for (a = 0; a < 3; ++a) v[a] -= T[3 * (i - 1) + a] * zeta_p;
        sf_mat3_apply(w, R + 9 * i, v);
        if (!(w[2] > 0.0)) return 0;
    }
    return 1;
}

/* Far points, the driver's last check. A point near the focus of expansion
 * has almost no parallax: noise decides the sign of its unconstrained inverse
 * depth, and the linear step holds it at the floor SF_SB_FAR_RATIO mean(zeta)
 * (sf_sb_refit_floor). Every point below twice the floor (a non-positive
 * inverse depth from any method included) is set to the floor and counted in
 * *far; its own reprojection residual must then stay within SB_MISFIT times
 * the noise level (sigma_hat, or the solution's RMS residual when there is no
 * sigma_hat): a point whose data contradict a far depth as well contradict
 * every positive depth (a track that does not follow the rigid motion), and
 * the solve fails with SUBSFM_ERR_POINT_AT_INFINITY rather than invent one. */
static subsfm_status far_points_check(sb_problem *pb, double sigma, int *far)
{
    sb_work *w = &pb->w;
    const int np = pb->np, nf = pb->nf;
    double floor = 0.0, limit;
    int p;
    *far = 0;
    if (!sf_all_finite(w->zeta, np)) return SUBSFM_ERR_POINT_AT_INFINITY;
    for (p = 0; p < np; ++p) floor += w->zeta[p];
    floor *= SF_SB_FAR_RATIO / np;
    if (!(floor > 0.0)) return SUBSFM_ERR_POINT_AT_INFINITY;
    for (p = 0; p < np; ++p)
        if (!(w->zeta[p] >= 2.0 * floor)) {
            w->zeta[p] = floor;
            ++*far;
        }
    for (p = 0; p < np; ++p) /* in front of every camera (a far point always is) */
        if (!in_front_of_cameras(pb->x, nf, w->R, w->T, w->zeta[p], p)) return SUBSFM_ERR_POINT_AT_INFINITY;
    if (*far == 0) return SUBSFM_OK;
    if (*far == np) return SUBSFM_ERR_POINT_AT_INFINITY;
    limit = SB_MISFIT * (sigma > 0.0 ? sigma : sf_sb_reprojection_rms(pb->x, np, nf, w->R, w->T, w->zeta));
    for (p = 0; p < np; ++p)
        if (w->zeta[p] == floor && !(point_reprojection_rms(pb->x, np, nf, w->R, w->T, floor, p) <= limit))
            return SUBSFM_ERR_POINT_AT_INFINITY;
    return SUBSFM_OK;
}


static void fill_report(subsfm_sb_report *rep, const sb_problem *pb, const sb_candidate *best, double sigma,
                        int far)
{
    int i;
    subsfm_sb_report_init(rep);
    rep->motion = best->motion;
    rep->method = best->method;
    rep->iterations = best->outcome.iterations;
    rep->converged = best->outcome.converged;
    for (i = 0; i < 3 && i < pb->kmin; ++i) rep->singular_values[i] = pb->w.s[i];
    rep->residual = sf_sb_reprojection_rms(pb->x, pb->np, pb->nf, pb->w.R, pb->w.T, pb->w.zeta);
    memcpy(rep->normal, best->outcome.normal, sizeof rep->normal);
    rep->noise_level = sigma;
    rep->far_points = far;
    rep->inliers = pb->np;
    rep->data_noise_level = pb->o.noise_sigma;   /* the default solve's rule (sb_pipeline.c) */
    rep->misfit = pb->o.noise_sigma > 0.0 &&
                  !(rep->residual <= SUBSFM_SB_OK_RESIDUAL_FACTOR * pb->o.noise_sigma);
}

/* Z = 1/zeta with mean(Z) = 1 over the points that are not far, T with the
 * same scale, R as solved. */
static void write_outputs(double *R, double *T, double *Z, const sb_problem *pb, int far)
{
    const sb_work *w = &pb->w;
    const int np = pb->np;
    double meanZ = 0.0, floor = far > 0 ? w->zeta[0] : 0.0;
    int i, p;
    for (p = 0; p < np; ++p)
        if (w->zeta[p] < floor) floor = w->zeta[p];
    for (p = 0; p < np; ++p)
        if (!(far > 0 && w->zeta[p] == floor)) meanZ += 1.0 / w->zeta[p];
    meanZ /= np - far;
    memcpy(R, w->R, sizeof(double) * 9 * (size_t)pb->nf);
    T[0] = T[1] = T[2] = 0.0;
    for (i = 0; i < 3 * pb->n; ++i) T[3 + i] = w->T[i] / meanZ;
    for (p = 0; p < np; ++p) Z[p] = 1.0 / (w->zeta[p] * meanZ);
}

static subsfm_status solve_in_arena(sf_arena *arena, double *R, double *T, double *Z, subsfm_sb_report *report,
                                    const double *x, int nf, int np, const double *R_init,
                                    const subsfm_sb_options *opts, void *workspace, size_t workspace_size)
{
    sb_problem pb;
    sb_candidate best;
    subsfm_sb_report rep;
    size_t needed = 0;
    double sigma = 0.0;
    int motion, far = 0;
    subsfm_status st = validate(&pb, R, T, Z, report, x, nf, np, opts);
    if (st != SUBSFM_OK) return st;
    st = sf_sb_measure(&needed, np, nf, pb.o.method, pb.o.motion, pb.o.multiple_b_count);
    if (st != SUBSFM_OK) return st;
    st = sf_workspace_check(workspace, workspace_size, needed);
    if (st != SUBSFM_OK) return st;
    sf_arena_init_guarded(arena, workspace, workspace_size);
    st = sf_sb_layout(arena, &pb.w, np, nf, pb.o.method, pb.o.motion, pb.o.multiple_b_count);
    if (st != SUBSFM_OK) return st;
    if (arena->exhausted || arena->overflow) return SUBSFM_ERR_INTERNAL;
    st = sf_sb_check_input(x, nf, np, R_init, pb.w.order);
    if (st != SUBSFM_OK) return st;
    pb.x = x;
    pb.nf = nf;
    pb.np = np;
    pb.n = nf - 1;
    pb.kmin = 2 * np < pb.n ? 2 * np : pb.n;
    pb.R_init = R_init;
    if ((st = frame0_data(&pb)) != SUBSFM_OK) return st;

    if ((st = first_factorization(&pb)) != SUBSFM_OK) return st;
    if (!translation_measurable(&pb)) return rotation_only_result(R, T, Z, report, &pb);

    motion = pb.o.motion != SUBSFM_MOTION_AUTO ? pb.o.motion : sf_sb_motion_of_method(pb.o.method);
    st = motion == SUBSFM_MOTION_AUTO ? sf_sb_choose_motion(&pb, &best, &sigma) : sf_sb_solve_forced(&pb, motion, &best);
    if (st != SUBSFM_OK) return st;

    /* the final factorization, at the chosen solution, for the report */
    if ((st = sf_sb_factor_current(&pb, 1)) != SUBSFM_OK) return st;
    if (sigma == 0.0) sigma = sf_sb_noise_level(pb.w.s, pb.kmin, np, pb.n, pb.o.noise_sigma);
    if (!sf_all_finite(pb.w.T, 3 * (size_t)pb.n) || !sf_all_finite(pb.w.R, 9 * (size_t)nf))
        return SUBSFM_ERR_NO_CONVERGENCE;
    if ((st = far_points_check(&pb, sigma, &far)) != SUBSFM_OK) return st;

    fill_report(&rep, &pb, &best, sigma, far);
    write_outputs(R, T, Z, &pb, far);
    sf_sb_write_report(report, &rep);
    return best.outcome.converged && !rep.misfit ? SUBSFM_OK : SUBSFM_NOT_CONVERGED;
}

/* The layers of subsfm_sb_solve, each calling only the layers below it (no
 * recursion; make check-stack checks the call graph):
 *   subsfm_sb_solve: the robust / masked front (sb_tracks.c, sb_robust.c) or
 *     -> sf_sb_solve_complete: the default pipeline (sb_pipeline.c) or
 *       -> sf_sb_solve_paper: the paper's path of this file, inside a guarded
 *          arena (core.h: under ASan the gaps between the carved regions are
 *          poisoned), released on every return.
 * The size queries pair with them (sb_layout.c). */
subsfm_status sf_sb_solve_paper(double *R, double *T, double *Z, subsfm_sb_report *report,
                                const double *x, int nf, int np, const double *R_init,
                                const subsfm_sb_options *opts, void *workspace, size_t workspace_size)
{
    sf_arena arena;
    subsfm_status st;
    sf_arena_init(&arena, NULL, 0);
    st = solve_in_arena(&arena, R, T, Z, report, x, nf, np, R_init, opts, workspace, workspace_size);
    sf_arena_release(&arena);
    return st;
}

subsfm_status sf_sb_solve_complete(double *R, double *T, double *Z, subsfm_sb_report *report,
                                   const double *x, int nf, int np, const double *R_init,
                                   const subsfm_sb_options *opts, void *workspace, size_t workspace_size)
{
    sb_problem pb;
    subsfm_status st = validate(&pb, R, T, Z, report, x, nf, np, opts);
    if (st != SUBSFM_OK) return st;
    if (sf_sb_pipeline_applies_to(&pb.o, np)) /* the default solve (sb_pipeline.c, issue 11) */
        return sf_sb_pipeline_solve(R, T, Z, report, x, nf, np, R_init, &pb.o, workspace, workspace_size);
    return sf_sb_solve_paper(R, T, Z, report, x, nf, np, R_init, &pb.o, workspace, workspace_size);
}

subsfm_status subsfm_sb_solve(double *R, double *T, double *Z, subsfm_sb_report *report,
                              const double *x, int nf, int np, const double *R_init,
                              const subsfm_sb_options *opts, void *workspace, size_t workspace_size)
{
    subsfm_sb_options o;
    subsfm_status st;
    if (R == NULL || T == NULL || Z == NULL || x == NULL) return SUBSFM_ERR_NULL_POINTER;
    st = sf_sb_adopt_options(&o, opts);
    if (st != SUBSFM_OK) return st;
    if (o.robust == SUBSFM_SB_ROBUST_ALWAYS) /* the robust mode (sb_tracks.c, sb_robust.c) */
        return subsfm_sb_solve_visible(R, T, Z, NULL, report, x, NULL, nf, np, R_init, opts, workspace,
                                       workspace_size);
    if (o.robust == SUBSFM_SB_ROBUST_AUTO) /* the default solve, its answer tested (sb_tracks.c) */
        return sf_sbt_solve_auto(R, T, Z, NULL, report, x, nf, np, R_init, &o, workspace, workspace_size);
    return sf_sb_solve_complete(R, T, Z, report, x, nf, np, R_init, &o, workspace, workspace_size);
}
