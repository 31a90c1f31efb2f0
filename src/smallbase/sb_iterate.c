/* sb_iterate.c - Algorithm 1 of paper 000: the rotations (step 1), the
 * displacement matrix and its factorization (steps 2-3), one method step per
 * iteration (step 4), with the safeguards and the Anderson acceleration of
 * the outer iteration that are not in the paper. */
#include "smallbase/sb_driver.h"
#include <math.h>
#include <string.h>

static subsfm_status method_step(int method, sf_sb_state *st)
{
    switch (method) {
    case SUBSFM_SB_METHOD_GENERAL: return sf_sb_step_general(st);
    case SUBSFM_SB_METHOD_LINEAR: return sf_sb_step_linear(st);
    case SUBSFM_SB_METHOD_LINEAR_MOTION: return sf_sb_step_linear_motion(st);
    default: return sf_sb_step_planar(method, st);
    }
}

static int rank_of_motion(int motion)
{
    return motion == SUBSFM_MOTION_GENERAL ? 3 : motion == SUBSFM_MOTION_PLANAR ? 2 : 1;
}

subsfm_status sf_sb_rotations(sb_problem *pb, int use_estimate)
{
    sb_work *w = &pb->w;
    int i;
    sf_mat3_identity(w->R);
    for (i = 1; i < pb->nf; ++i) {
        /* with an estimate, w->R holds the previous rotations: start from them */
        subsfm_status st = sf_sb_rotation_step_weighted(w->R + 9 * i, pb->x, pb->np, i,
                                                        use_estimate ? w->T + 3 * (i - 1) : NULL,
                                                        w->zeta, w->ray_weight + (size_t)i * pb->np,
                                                        use_estimate ? w->R + 9 * i : NULL);
        if (st != SUBSFM_OK) return st;
    }
    return SUBSFM_OK;
}

/* Steps 2-3: D (corrected), A = P D W and its SVD (skipped when svd = 0). */
static subsfm_status factor_current_svd(sb_problem *pb, int have_estimate, int svd)
{
    sb_work *w = &pb->w;
    const int np = pb->np, n = pb->n;
    size_t lwork = w->scratch_doubles - (size_t)2 * np * n;
    subsfm_status st = sf_sb_displacement_matrix(w->D, pb->x, np, pb->nf, w->R);
    if (st != SUBSFM_OK) return st;
    if (have_estimate && pb->o.correct_approximation) sf_sb_correct_displacements(w->D, np, n, w->T, w->zeta);
    memcpy(w->A, w->D, sizeof(double) * (size_t)2 * np * n);
    if (pb->o.whiten) sf_sb_whiten_columns(w->A, 2 * np, n, 2 * np, 0);
    sf_sb_project_rotation_out(w->A, n, w->q1, np);
    if (!svd) return SUBSFM_OK;
    return sf_sb_factor_displacements(w->S, w->s, w->Vt, w->A, np, n, w->scratch,
                                      w->scratch + (size_t)2 * np * n, lwork);
}

subsfm_status sf_sb_factor_current(sb_problem *pb, int have_estimate)
{
    return factor_current_svd(pb, have_estimate, 1);
}

static void fill_state(sf_sb_state *st, sb_problem *pb, int rank, int have_estimate, int iteration,
                       double last_change)
{
    sb_work *w = &pb->w;
    st->last_change = last_change;
    st->np = pb->np;
    st->nf = pb->nf;
    st->n = pb->n;
    st->x = pb->x;
    st->xs = w->xs;
    st->ys = w->ys;
    st->qr = w->qr;
    st->qtau = w->qtau;
    st->q1 = w->q1;
    st->A = w->A;
    st->S = w->S;
    st->s = w->s;
    st->Vt = w->Vt;
    st->kmin = pb->kmin;
    st->rank = rank;
    st->have_estimate = have_estimate;
    st->iteration = iteration;
    st->zeta = w->zeta;
    st->Tw = w->Tw;
    st->opts = &pb->o;
    st->scratch = w->scratch;
    st->scratch_doubles = w->scratch_doubles;
    st->persist = w->persist;
    st->persist_doubles = w->persist_doubles;
}

/* After the method step: T from Tw, and the rotations of step 1 of the next
 * iteration from the new (T, zeta); returns the reprojection residual. */
static subsfm_status complete_iterate(sb_problem *pb, double *residual)
{
    sb_work *w = &pb->w;
    subsfm_status s;
    memcpy(w->T, w->Tw, sizeof(double) * 3 * (size_t)pb->n);
    if (pb->o.whiten) sf_sb_whiten_columns(w->T, 3, pb->n, 3, 1);
    s = sf_sb_rotations(pb, 1);
    if (s != SUBSFM_OK) return s;
    *residual = sf_sb_reprojection_rms(pb->x, pb->np, pb->nf, w->R, w->T, w->zeta);
    return SUBSFM_OK;
}

/* 1 when the first np entries of v are positive (inverse depths). */
static int positive_inverse_depths(const double *v, int np)
{
    int i;
    for (i = 0; i < np; ++i)
        if (!(v[i] > 0.0)) return 0;
    return 1;
}

/* Algorithm 1 with the given method from the start (T = 0 or R_init).
 * Safeguards (not in the paper): the plain iteration can fall into a 2-cycle
 * or diverge at large tau (about 1% of scenes above tau 0.45). An iterate
 * whose reprojection residual exceeds twice the previous one is pulled back
 * halfway towards the previous iterate (up to 6 times) before it is kept.
 * Acceleration: from the third iteration on, Anderson mixing of the last
 * iterates (kept only when it does not raise the residual above twice the
 * previous one; else the plain iterate is used and the history restarts). */
subsfm_status sf_sb_iterate(sb_problem *pb, int motion, int method, sb_outcome *out, int start_ready)
{
    sb_work *w = &pb->w;
    const int np = pb->np, n = pb->n, nf = pb->nf, dim = np + 3 * n;
    sf_sb_state st;
    subsfm_status s;
    double res_prev = HUGE_VAL, last_change = HUGE_VAL;
    int it, have = 0, i;
    memset(w->persist, 0, sizeof(double) * w->persist_doubles);
    sf_anderson_reset(&w->an);
    memset(st.normal, 0, sizeof st.normal);
    memset(out, 0, sizeof *out);
    if (!start_ready) {
        if (pb->R_init != NULL) {
            memcpy(w->R, pb->R_init, sizeof(double) * 9 * (size_t)nf);
            sf_mat3_identity(w->R);
        } else {
            s = sf_sb_rotations(pb, 0);
            if (s != SUBSFM_OK) return s;
        }
    }
    for (it = 1; it <= pb->o.max_iterations; ++it) {
        double change, res;
        int half;
        fill_state(&st, pb, rank_of_motion(motion), have, it, last_change);
        /* a converging general or planar step refits the previous iterate from A
         * alone (sf_sb_refit_only): the factorization is not needed */
        if (!(it == 1 && start_ready)) { /* start_ready: the caller factored the start */
            int refit_only = (method == SUBSFM_SB_METHOD_GENERAL || sf_sb_is_planar_method(method)) &&
                             sf_sb_refit_only(&st);
            s = factor_current_svd(pb, have, !refit_only);
            if (s != SUBSFM_OK) return s;
        }
        s = method_step(method, &st);
        if (s != SUBSFM_OK) return s;
        memcpy(w->T, w->Tw, sizeof(double) * 3 * (size_t)n);
        if (pb->o.whiten) sf_sb_whiten_columns(w->T, 3, n, 3, 1);
        if (have) {
            /* Anderson acceleration (depth SB_DEPTH) of the fixed-point map
             * x_k -> G(x_k) of the outer iteration, x = (zeta, T) (core/dlr.h);
             * declined for a non-positive inverse depth */
            sf_anderson_push(&w->an, w->x_prev, w->x);
            if (sf_anderson_mix(w->D, &w->an) && positive_inverse_depths(w->D, np)) {
                /* D is free until the next factor_current: use it as scratch */
                double mean = 0.0;
                for (i = 0; i < np; ++i) mean += w->D[i];
                mean /= np;
                for (i = 0; i < np; ++i) w->zeta[i] = w->D[i] / mean;
                for (i = 0; i < 3 * n; ++i) w->T[i] = w->D[np + i] * mean;
            }
        }
        memcpy(w->Tw, w->T, sizeof(double) * 3 * (size_t)n);
        if (pb->o.whiten) sf_sb_whiten_columns(w->Tw, 3, n, 3, 0);
        s = sf_sb_rotations(pb, 1);
        if (s != SUBSFM_OK) return s;
        /* the residual guards against jumps; once the iterates settle it is skipped */
        res = last_change < 1e-2 ? res_prev : sf_sb_reprojection_rms(pb->x, np, nf, w->R, w->T, w->zeta);
        if (have && !(res <= 2.0 * res_prev) && w->an.count > 0) {
            /* the accelerated iterate is worse: back to the plain one */
            memcpy(w->x, sf_anderson_newest_g(&w->an), sizeof(double) * dim);
            sf_anderson_reset(&w->an);
            s = complete_iterate(pb, &res);
            if (s != SUBSFM_OK) return s;
        }
        for (half = 0; have && !(res <= 2.0 * res_prev) && half < 6; ++half) {
            for (i = 0; i < np; ++i) w->zeta[i] = 0.5 * (w->zeta[i] + w->zeta_prev[i]);
            for (i = 0; i < 3 * n; ++i) w->T[i] = 0.5 * (w->T[i] + w->T_prev[i]);
            memcpy(w->Tw, w->T, sizeof(double) * 3 * (size_t)n);
            if (pb->o.whiten) sf_sb_whiten_columns(w->Tw, 3, n, 3, 0);
            s = complete_iterate(pb, &res);
            if (s != SUBSFM_OK) return s;
        }
        out->iterations = it;
        change = have ? sf_sb_change(w->R, w->R_prev, w->T, w->T_prev, w->zeta, w->zeta_prev, np, nf) : HUGE_VAL;
        memcpy(w->R_prev, w->R, sizeof(double) * 9 * (size_t)nf);
        memcpy(w->T_prev, w->T, sizeof(double) * 3 * (size_t)n);
        memcpy(w->zeta_prev, w->zeta, sizeof(double) * np);
        res_prev = res;
        have = 1;
        last_change = change;
        if (change < pb->o.tolerance) { out->converged = 1; break; }
    }
    memcpy(out->normal, st.normal, sizeof st.normal);
    return SUBSFM_OK;
}

