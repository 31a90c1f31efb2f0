/* planar_method.c - the planar methods' hook into the small-baseline driver
 * (sb_internal.h: sf_sb_planar_sizes, sf_sb_step_planar): the linear
 * estimate of the method's system (planar_steps.c), the safeguard against the
 * previous iterate, and the rank-2 refit kept inside positive depths. */
#include "planar.h"
#include "smallbase/sb_internal.h"
#include "core/linalg.h"
#include <math.h>
#include <string.h>

/* ---- the hook into the driver of sb_solve.c (sb_internal.h) ------------------------
 * persist (doubles): the sf_planar_state, then the refit basis V (3x2) and its
 * coefficients M (2 x n) with Tw = V M, then a candidate: zeta (np), V (6),
 * M (2n), Tw (3n). Only the state lives across iterations: the previous
 * iterate comes from the driver (st->zeta, st->Tw). */

static size_t state_doubles(void) { return (sizeof(sf_planar_state) + sizeof(double) - 1) / sizeof(double); }

static int planar_method_of(int sb_method)
{
    switch (sb_method) {
    case SUBSFM_SB_METHOD_SINGLE_B: return SF_PLANAR_SINGLE_B;
    case SUBSFM_SB_METHOD_MULTIPLE_B: return SF_PLANAR_MULTIPLE_B;
    case SUBSFM_SB_METHOD_INTERSECTION: return SF_PLANAR_INTERSECTION;
    case SUBSFM_SB_METHOD_HYBRID: return SF_PLANAR_HYBRID;
    default: return -1;
    }
}

subsfm_status sf_sb_planar_sizes(int method, int np, int nf, int m, size_t *scratch_doubles,
                                 size_t *persist_doubles)
{
    sf_arena a;
    sf_planar_ws ws;
    size_t n = nf > 1 ? (size_t)nf - 1 : 1;
    int pm = planar_method_of(method);
    if (pm < 0) return SUBSFM_ERR_BAD_OPTION;
    sf_arena_measure(&a);
    sf_arena_doubles(&a, (size_t)4 * np); /* S_full */
    sf_planar_layout(&a, np, pm, m, &ws);
    if (a.overflow) return SUBSFM_ERR_SIZE_OVERFLOW;
    *scratch_doubles = a.used / sizeof(double) + 1;
    *persist_doubles = state_doubles() + 12 + 4 * n + (size_t)np + 3 * n + 9 * (n + 1) + 3 * n + np;
    return SUBSFM_OK;
}

static void basis_times_coefficients(double *Tw, const double V[6], const double *M, int n)
{
    int i, k;
    for (i = 0; i < n; ++i)
        for (k = 0; k < 3; ++k) Tw[3 * i + k] = V[k] * M[2 * i] + V[3 + k] * M[2 * i + 1];
}

/* V (3x2) and M (2 x n) with V M the best rank-2 approximation of Tw (3 x n):
 * V the two leading eigenvectors of Tw Tw^T, M = V^T Tw. */
static subsfm_status rank2_basis(double V[6], double *M, const double *Tw, int n)
{
    double g[9], w[3], work[16];
    int i, j, k;
    subsfm_status s;
    memset(g, 0, sizeof g);
    for (i = 0; i < n; ++i)
        for (j = 0; j < 3; ++j)
            for (k = 0; k < 3; ++k) g[j + 3 * k] += Tw[3 * i + j] * Tw[3 * i + k];
    if ((s = sf_sym_eig('V', 3, g, 3, w, work, 16)) != SUBSFM_OK) return s;
    memcpy(V, g + 6, 3 * sizeof(double)); /* largest eigenvalue first */
    memcpy(V + 3, g + 3, 3 * sizeof(double));
    for (i = 0; i < n; ++i)
        for (j = 0; j < 2; ++j) M[2 * i + j] = sf_dot3(V + 3 * j, Tw + 3 * i);
    return SUBSFM_OK;
}

/* The axis single-b candidate (z, A, normal) with the smallest image
 * residual of (1) after the rotation fit, the residual the iteration itself
 * minimises next. The paper (Algorithm 2 step 1(c), and single b's "best of
 * X, Y, Z") keeps the smallest v1^2 + v2^2, which under noise often picks
 * an axis lying almost in the plane of motion and a normal far off (at
 * 10^5 points, tau 0.1-0.2, 1 px: Z with n_z = 0.018, v1^2 + v2^2 = 0.009
 * against 0.054 for the right Y, normal 78 degrees off). *found 1 + the
 * axis, 0 when no axis gives one. tmp: 9 nf + 3 n + np doubles; zbest np. */
static subsfm_status best_axis_by_residual(double *zbest, double Abest[6], double nbest[3], int *found,
                                           sf_planar_state *ps, const sf_sb_state *st, const double *S_full,
                                           const sf_planar_params *prm0, sf_planar_ws *ws, double *tmp)
{
    const int np = st->np, n = st->n, nf = st->nf;
    double *R = tmp, *T = R + 9 * (size_t)nf, *z = T + 3 * (size_t)n, best = HUGE_VAL;
    sf_planar_params prm = *prm0;
    int axis, i, k;
    prm.method = SF_PLANAR_SINGLE_B;
    *found = 0; /* 1 + the best axis */
    for (axis = 0; axis < 3; ++axis) {
        sf_planar_state trial = *ps;
        double A[6], nrm[3], res;
        subsfm_status s;
        prm.axis = axis;
        s = sf_planar_solve_system(z, A, nrm, st->xs, st->ys, np, st->qr, st->qtau, S_full, &prm, &trial, ws);
        if (s == SUBSFM_ERR_DEGENERATE) continue;
        if (s != SUBSFM_OK) return s;
        for (i = 0; i < n; ++i)
            for (k = 0; k < 3; ++k)
                T[3 * i + k] = A[k] * st->Vt[(size_t)i * st->kmin] + A[3 + k] * st->Vt[1 + (size_t)i * st->kmin];
        if (st->opts->whiten) sf_sb_whiten_columns(T, 3, n, 3, 1);
        sf_mat3_identity(R);
        s = SUBSFM_OK;
        for (i = 1; i < nf && s == SUBSFM_OK; ++i)
            s = sf_sb_rotation_step(R + 9 * (size_t)i, st->x, np, i, T + 3 * (size_t)(i - 1), z);
        if (s != SUBSFM_OK) continue;
        res = sf_sb_reprojection_rms(st->x, np, nf, R, T, z);
        if (isfinite(res) && res < best) {
            best = res;
            memcpy(nbest, nrm, sizeof(double) * 3);
            if (Abest != NULL) memcpy(Abest, A, sizeof A);
            if (zbest != NULL) memcpy(zbest, z, sizeof(double) * (size_t)np);
            *found = 1 + axis;
        }
    }
    return SUBSFM_OK;
}

/* The start of the multiple-b iteration (Algorithm 2 step 1(c)): the normal
 * of the axis single-b candidate with the smallest residual
 * (best_axis_by_residual) starts the cone; none: the method's own start. */
static subsfm_status start_normal_by_residual(sf_planar_state *ps, const sf_sb_state *st,
                                              const double *S_full, const sf_planar_params *prm0,
                                              sf_planar_ws *ws, double *tmp)
{
    double best_n[3];
    int found;
    subsfm_status s = best_axis_by_residual(NULL, NULL, best_n, &found, ps, st, S_full, prm0, ws, tmp);
    if (s != SUBSFM_OK || !found) return s;
    memcpy(ps->normal, best_n, sizeof best_n);
    ps->have_normal = 1;
    return SUBSFM_OK;
}

/* The refit's step from the start (zs, Vs, Ms) to (st->zeta, V, M) when it
 * makes an inverse depth non-positive (measured: 3 of 1000 scenes at 2 px,
 * tau 0.1-0.2, then failed with POINT_AT_INFINITY): the step is shortened to
 * half the fraction that reaches the first zero depth, and halved again
 * (at most 4 times) until the cost of (2) falls below the start's; when
 * none does, the start is kept. Keeping the start outright, as before,
 * left the iterate unchanged, which the driver reads as converged: on 1 of
 * 1000 scenes at 2 px the solve then stopped after 3 iterations, 42 degrees
 * off in translation, where the shortened step goes on to the solution of
 * the data (20 degrees, as the optimal algorithm). tmp: np + 6 + 5n doubles. */
static void refit_inside_positive_depths(sf_sb_state *st, double V[6], double *M, const double *zs,
                                         const double Vs[6], const double *Ms, double *tmp)
{
    const int np = st->np, n = st->n;
    double *zt = tmp, *Vt = zt + np, *Mt = Vt + 6, *Tt = Mt + 2 * (size_t)n, t = HUGE_VAL, cost_start;
    int i, tries;
    for (i = 0; i < np; ++i) {
        if (!(zs[i] > 0.0)) return; /* the start itself is not inside: leave the refit's answer */
        if (!isfinite(st->zeta[i])) {
            t = 0.0; /* no step to shorten: the start */
        } else if (!(st->zeta[i] > 0.0)) {
            double f = zs[i] / (zs[i] - st->zeta[i]); /* in (0, 1]: where depth i reaches zero */
            if (f < t) t = f;
        }
    }
    if (t == HUGE_VAL) return; /* every depth positive */
    basis_times_coefficients(Tt, Vs, Ms, n);
    cost_start = sf_sb_cost(zs, Tt, st->A, st->q1, st->xs, st->ys, np, n, st->scratch);
    for (tries = 0, t *= 0.5; tries < 5 && t > 0.0; ++tries, t *= 0.5) {
        double c;
        for (i = 0; i < np; ++i) zt[i] = zs[i] + t * (st->zeta[i] - zs[i]);
        for (i = 0; i < 6; ++i) Vt[i] = Vs[i] + t * (V[i] - Vs[i]);
        for (i = 0; i < 2 * n; ++i) Mt[i] = Ms[i] + t * (M[i] - Ms[i]);
        basis_times_coefficients(Tt, Vt, Mt, n);
        c = sf_sb_cost(zt, Tt, st->A, st->q1, st->xs, st->ys, np, n, st->scratch);
        if (c < cost_start) break;
    }
    if (tries == 5 || !(t > 0.0)) { /* no shorter step lowers the cost: the start */
        memcpy(zt, zs, sizeof(double) * (size_t)np);
        memcpy(Vt, Vs, sizeof(double) * 6);
        memcpy(Mt, Ms, sizeof(double) * 2 * (size_t)n);
    }
    memcpy(st->zeta, zt, sizeof(double) * (size_t)np);
    memcpy(V, Vt, sizeof(double) * 6);
    memcpy(M, Mt, sizeof(double) * 2 * (size_t)n);
}

/* The method's linear estimate (zc, its basis Vc = A, coefficients Mc from
 * the right singular vectors, Twc = Vc Mc, the normal) from the current SVD.
 * Returns a failure of the set-up; *step is the status of the estimate. */
static subsfm_status planar_candidate(subsfm_status *step, double *zc, double *Vc, double *Mc,
                                      double *Twc, double nrm[3], int pm, const sf_sb_state *st,
                                      sf_planar_state *ps)
{
    const int np = st->np, n = st->n, n2 = 2 * np;
    const subsfm_sb_options *o = st->opts;
    double A[6], *S_full;
    sf_planar_params prm;
    sf_planar_ws ws;
    sf_arena a;
    subsfm_status s;
    int i, j;
    prm.method = o->use_known_normal ? SF_PLANAR_KNOWN_NORMAL : pm;
    prm.m = o->multiple_b_count;
    prm.alpha = o->multiple_b_alpha_deg * (SF_PLANAR_TWO_PI / 360.0);
    memcpy(prm.known_normal, o->known_normal, sizeof prm.known_normal);
    prm.axis = -1;
    sf_arena_init(&a, st->scratch, st->scratch_doubles * sizeof(double));
    S_full = sf_arena_doubles(&a, (size_t)4 * np);
    sf_planar_layout(&a, np, pm, o->multiple_b_count, &ws);
    if (a.exhausted || a.overflow || S_full == NULL) return SUBSFM_ERR_INTERNAL;
    /* S_full = H^T S diag(s): the left factor of A = P D W in 2np-space. */
    for (j = 0; j < 2; ++j)
        for (i = 0; i < n2; ++i) S_full[i + (size_t)j * n2] = st->S[i + (size_t)j * n2] * st->s[j];
    if (!ps->have_normal && (pm == SF_PLANAR_MULTIPLE_B || pm == SF_PLANAR_HYBRID) &&
        prm.method != SF_PLANAR_KNOWN_NORMAL) {
        s = start_normal_by_residual(ps, st, S_full, &prm, &ws, Twc + 3 * (size_t)n);
        if (s != SUBSFM_OK) return s;
    }
    if (pm == SF_PLANAR_SINGLE_B && prm.method != SF_PLANAR_KNOWN_NORMAL && !ps->single_axis) {
        /* single b's "best of X, Y, Z" by the residual, not v1^2 + v2^2, at
         * the first estimate; that axis is kept (re-ranked every iteration,
         * 2 of the 4564 bits_compare solves alternated between axes to the
         * iteration limit) */
        s = best_axis_by_residual(zc, A, nrm, &ps->single_axis, ps, st, S_full, &prm, &ws, Twc + 3 * (size_t)n);
        if (s != SUBSFM_OK) return s;
        *step = ps->single_axis ? SUBSFM_OK : SUBSFM_ERR_DEGENERATE;
    } else {
        if (pm == SF_PLANAR_SINGLE_B && prm.method != SF_PLANAR_KNOWN_NORMAL) prm.axis = ps->single_axis - 1;
        *step = sf_planar_solve_system(zc, A, nrm, st->xs, st->ys, np, st->qr, st->qtau, S_full, &prm, ps, &ws);
    }
    if (*step == SUBSFM_OK) {
        /* T W = A M^T: the candidate basis is A, its coefficients the right
         * singular vectors (Mc 2 x n). */
        memcpy(Vc, A, sizeof A);
        for (i = 0; i < n; ++i) {
            Mc[2 * i] = st->Vt[(size_t)i * st->kmin];
            Mc[2 * i + 1] = st->Vt[1 + (size_t)i * st->kmin];
        }
        basis_times_coefficients(Twc, Vc, Mc, n);
    }
    return SUBSFM_OK;
}

subsfm_status sf_sb_step_planar(int method, sf_sb_state *st)
{
    const int np = st->np, n = st->n;
    const subsfm_sb_options *o = st->opts;
    sf_planar_state *ps = (sf_planar_state *)(void *)st->persist;
    double *V = st->persist + state_doubles(), *M = V + 6;
    double *zc = M + 2 * (size_t)n, *Vc = zc + np, *Mc = Vc + 6, *Twc = Mc + 2 * (size_t)n;
    double nrm[3], cost_new, cost_old = HUGE_VAL, cost, mean = 0.0;
    subsfm_status s = SUBSFM_ERR_DEGENERATE; /* no linear estimate */
    int i, take_new, pm = planar_method_of(method), linear = !sf_sb_refit_only(st);
    if (pm < 0) return SUBSFM_ERR_BAD_OPTION;
    if (np < SF_PLANAR_MIN_POINTS) return SUBSFM_ERR_BAD_SIZE;
    if (linear) {
        /* a new linear estimate (converging, only the refit of the previous
         * iterate runs: sf_sb_refit_only) */
        subsfm_status setup;
        if (st->kmin < 2 || !(st->s[1] > 0.0)) return SUBSFM_ERR_DEGENERATE;
        if (!ps->initialised) sf_planar_state_init(ps, o->seed);
        setup = planar_candidate(&s, zc, Vc, Mc, Twc, nrm, pm, st, ps);
        if (setup != SUBSFM_OK) return setup;
        if (s != SUBSFM_OK && !st->have_estimate) return s;
    }
    /* The safeguard of the general solver: keep the previous iterate when the
     * new one fits the current displacements worse (or the step failed), and
     * refit from it. Without the refit (refit_steps = 0, the paper's
     * iteration) a rejected step leaves the iterate unchanged, which the
     * driver reads as converged: there only a step that fails or raises the
     * cost fourfold is rejected (measured: it turns the paper iteration's
     * divergences under noise into answers, without stopping it early). */
    cost_new = s == SUBSFM_OK ? sf_sb_cost(zc, Twc, st->A, st->q1, st->xs, st->ys, np, n, st->scratch) : HUGE_VAL;
    if (st->have_estimate) {
        /* the previous iterate as the driver left it (it may have been
         * accelerated or pulled back): its rank-2 part V M */
        s = rank2_basis(V, M, st->Tw, n);
        if (s != SUBSFM_OK) return s;
        basis_times_coefficients(st->Tw, V, M, n);
        if (linear) cost_old = sf_sb_cost(st->zeta, st->Tw, st->A, st->q1, st->xs, st->ys, np, n, st->scratch);
    }
    take_new = linear && (!st->have_estimate || cost_new < cost_old ||
                          (o->refit_steps == 0 && cost_new < 4.0 * cost_old));
    if (take_new) {
        memcpy(st->zeta, zc, sizeof(double) * (size_t)np);
        memcpy(V, Vc, sizeof(double) * 6);
        memcpy(M, Mc, sizeof(double) * 2 * (size_t)n);
    }
    if (o->refit_steps > 0) {
        /* the refit may push a far point's inverse depth through zero at
         * low signal: then only the part of its step that keeps every depth
         * positive is taken (refit_inside_positive_depths; the candidate
         * slots hold the start meanwhile) */
        memcpy(zc, st->zeta, sizeof(double) * (size_t)np);
        memcpy(Vc, V, sizeof(double) * 6);
        memcpy(Mc, M, sizeof(double) * 2 * (size_t)n);
        s = sf_sb_refit(st->zeta, V, M, st->Tw, &cost, SF_SB_REFIT_BASIS, 2, o->refit_steps, st->A,
                        st->q1, st->xs, st->ys, np, n, st->scratch, st->scratch_doubles);
        if (s != SUBSFM_OK) return s;
        refit_inside_positive_depths(st, V, M, zc, Vc, Mc, Twc + 3 * (size_t)n);
    }
    basis_times_coefficients(st->Tw, V, M, n);
    /* The normal: the method's own when its estimate stands as it came, else
     * that of the basis the refit (or the previous iterate) left. */
    if (!take_new || o->refit_steps > 0) sf_cross3(nrm, V, V + 3);
    if (!(sf_norm3(nrm) > 0.0) || !sf_all_finite(nrm, 3)) return SUBSFM_ERR_DEGENERATE;
    sf_planar_orient_normal(nrm);
    memcpy(st->normal, nrm, sizeof nrm);
    memcpy(ps->normal, nrm, sizeof nrm);
    ps->have_normal = 1;
    for (i = 0; i < np; ++i) mean += st->zeta[i] / np;
    s = sf_sb_normalise_scale(st->zeta, st->Tw, np, n);
    if (s != SUBSFM_OK) return s;
    for (i = 0; i < 2 * n; ++i) M[i] *= mean;
    return SUBSFM_OK;
}
