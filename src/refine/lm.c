/* lm.c - the Levenberg-Marquardt engine of src/refine, options and report.
 *
 * Normal equations of the weighted Gauss-Newton model (robust loss by
 * iteratively reweighted least squares, weights rho'(s)):
 *     [U + mu Dc   W       ] [dc]   [-gc]
 *     [W^T         V + mu Dp] [dp] = [-gp],
 * U, V, W the blocks of J^T diag(w) J, g = J^T diag(w) r, D = diag(J^T w J)
 * (Marquardt's scaling, floored). V is block diagonal (3x3 per point): with
 * V_p + mu D_p = L_p L_p^T and A_p = W_p L_p^{-T}, h_p = L_p^{-1} g_p,
 *     (U + mu Dc - A A^T) dc = -gc + A h,   dp_p = -L_p^{-T} (h_p + A_p^T dc),
 * one gemm for the reduced camera system, solved by Cholesky. The damping mu
 * follows Nielsen's rule: after an accepted step with gain ratio rho,
 * mu *= max(1/3, 1 - (2 rho - 1)^3); after a rejected one mu *= nu, nu *= 2.
 *
 * Robust losses use the weights rho'(s) alone, as Ceres does for rho'' <= 0. The
 * rank-one correction of Triggs et al. (Bundle adjustment - a modern synthesis,
 * 4.3) with its curvature floored was tried on the 10%-outlier scenes of
 * bench/bench_refine.py: it lowered Huber's median iterations (55 -> 28) but more
 * runs hit 100 iterations, and Cauchy then ended in other local minima (cost
 * -6%..+7%), so it was left out. */
#include "refine.h"
#include "core/linalg.h"
#include <float.h>
#include <math.h>

/* A damping this large relative to diag(J^T J) moves nothing: no decrease. */
#define LM_MU_MAX 1e20
/* Floor of the Marquardt scaling, relative to the largest diagonal entry. */
#define LM_DIAG_FLOOR 1e-12

void subsfm_refine_options_init(subsfm_refine_options *opts)
{
    if (opts == NULL) return;
    opts->struct_size = sizeof(subsfm_refine_options);
    opts->max_iterations = 100;
    opts->function_tolerance = 1e-12;
    opts->step_tolerance = 1e-12;
    opts->gradient_tolerance = 1e-12;
    opts->loss = SUBSFM_LOSS_NONE;
    opts->loss_scale_px = 1.0;
    opts->focal_px = 1.0;
    opts->planar = 0;
    opts->initial_damping = 1e-4;
}

void subsfm_refine_report_init(subsfm_refine_report *report)
{
    if (report == NULL) return;
    report->struct_size = sizeof(subsfm_refine_report);
    report->initial_cost = 0.0;
    report->final_cost = 0.0;
    report->iterations = 0;
    report->accepted = 0;
    report->termination = 0;
}

static int nonnegative_finite(double v) { return isfinite(v) && v >= 0.0; }
static int positive_finite(double v) { return isfinite(v) && v > 0.0; }

subsfm_status sf_refine_read_options(subsfm_refine_options *out, const subsfm_refine_options *opts)
{
    subsfm_refine_options defaults;
    subsfm_status st;
    subsfm_refine_options_init(out);
    if (opts == NULL) return SUBSFM_OK;
    subsfm_refine_options_init(&defaults);
    /* The first published layout is the current one. */
    st = sf_options_adopt(out, &defaults, sizeof defaults, opts, sizeof defaults);
    if (st != SUBSFM_OK) return st;
    if (out->max_iterations < 0 || !nonnegative_finite(out->function_tolerance) ||
        !nonnegative_finite(out->step_tolerance) || !nonnegative_finite(out->gradient_tolerance) ||
        out->loss < SUBSFM_LOSS_NONE || out->loss > SUBSFM_LOSS_CAUCHY ||
        !positive_finite(out->loss_scale_px) || !positive_finite(out->focal_px) ||
        (out->planar != 0 && out->planar != 1) || !positive_finite(out->initial_damping))
        return SUBSFM_ERR_BAD_OPTION;
    return SUBSFM_OK;
}

subsfm_status sf_refine_check_report(const subsfm_refine_report *report)
{
    if (report == NULL) return SUBSFM_OK;
    if (report->struct_size != sizeof(subsfm_refine_report)) return SUBSFM_ERR_BAD_STRUCT_SIZE;
    return SUBSFM_OK;
}

void sf_refine_write_report(subsfm_refine_report *report, const sf_lm_result *res)
{
    if (report == NULL) return;
    report->initial_cost = res->initial_cost;
    report->final_cost = res->final_cost;
    report->iterations = res->iterations;
    report->accepted = res->accepted;
    report->termination = res->termination;
}

void sf_lm_layout(sf_arena *a, int nf, int np, int nc, int nnz, size_t state_len, sf_lm_work *w)
{
    int ov = 0;
    size_t nobs = sf_size_mul((size_t)nf, (size_t)np, &ov);
    size_t ncc = sf_size_mul((size_t)nc, (size_t)nc, &ov);
    size_t n3 = sf_size_mul(3, (size_t)np, &ov);
    size_t ncp = sf_size_mul3((size_t)nc, 3, (size_t)np, &ov);
    if (ov) a->overflow = 1;
    w->state_a = sf_arena_doubles(a, state_len);
    w->state_b = sf_arena_doubles(a, state_len);
    w->r = sf_arena_doubles(a, sf_size_mul(nobs, 2, &a->overflow));
    w->r_new = sf_arena_doubles(a, sf_size_mul(nobs, 2, &a->overflow));
    w->weight = sf_arena_doubles(a, nobs);
    w->Jc = sf_arena_doubles(a, sf_size_mul3(nobs, 2, (size_t)nnz, &a->overflow));
    w->Jp = sf_arena_doubles(a, sf_size_mul(nobs, 6, &a->overflow));
    w->U = sf_arena_doubles(a, ncc);
    w->S = sf_arena_doubles(a, ncc);
    w->W = sf_arena_doubles(a, ncp);
    w->A = sf_arena_doubles(a, ncp);
    w->V = sf_arena_doubles(a, sf_size_mul(9, (size_t)np, &a->overflow));
    w->L = sf_arena_doubles(a, sf_size_mul(9, (size_t)np, &a->overflow));
    w->gc = sf_arena_doubles(a, (size_t)nc);
    w->gp = sf_arena_doubles(a, n3);
    w->Dc = sf_arena_doubles(a, (size_t)nc);
    w->Dp = sf_arena_doubles(a, n3);
    w->h = sf_arena_doubles(a, n3);
    w->dc = sf_arena_doubles(a, (size_t)nc);
    w->dp = sf_arena_doubles(a, n3);
    w->rhs = sf_arena_doubles(a, (size_t)nc);
}

subsfm_status sf_lm_loss_init(sf_lm_loss *loss, int type, double scale)
{
    loss->type = type;
    loss->c2 = scale * scale;
    /* a c2 of 0 (underflow) would make Huber's rho identically 0 and Cauchy's
     * 0 log(inf); an infinite one Cauchy's inf log(1) */
    if (type != SUBSFM_LOSS_NONE && !(loss->c2 >= DBL_MIN && loss->c2 <= DBL_MAX))
        return SUBSFM_ERR_BAD_OPTION;
    return SUBSFM_OK;
}

/* rho(s) and rho'(s) of the loss (header, refine section). */
static double loss_value(const sf_lm_loss *l, double s)
{
    double t;
    switch (l->type) {
    case SUBSFM_LOSS_HUBER: return s <= l->c2 ? s : 2.0 * sqrt(l->c2) * sqrt(s) - l->c2;
    case SUBSFM_LOSS_CAUCHY:
        t = s / l->c2;
        /* s / c2 may overflow for a tiny c2: then log(1 + t) = log s - log c2 */
        return l->c2 * (isfinite(t) ? log1p(t) : log(s) - log(l->c2));
    default: return s;
    }
}

static double loss_weight(const sf_lm_loss *l, double s)
{
    switch (l->type) {
    case SUBSFM_LOSS_HUBER: return s <= l->c2 ? 1.0 : sqrt(l->c2 / s);
    case SUBSFM_LOSS_CAUCHY: return 1.0 / (1.0 + s / l->c2);
    default: return 1.0;
    }
}

/* Observation k is made (problem's visibility mask; NULL: all are). */
static int observed(const sf_lm_problem *pb, size_t k)
{
    return pb->visible == NULL || pb->visible[k] != 0;
}

/* sum rho(s) over the observations made. */
static double robust_cost(const sf_lm_problem *pb, const sf_lm_loss *l, const double *r,
                          size_t nobs)
{
    double c = 0.0;
    size_t k;
    for (k = 0; k < nobs; ++k)
        if (observed(pb, k)) c += loss_value(l, r[2 * k] * r[2 * k] + r[2 * k + 1] * r[2 * k + 1]);
    return c;
}

static void zero(double *v, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) v[i] = 0.0;
}

/* U, V, W, g and D from the Jacobians and the weights rho'(s); returns the
 * weighted sum of squares sum w s (for the gradient test). */
static double accumulate_normal_equations(const sf_lm_problem *pb, const sf_lm_loss *loss,
                                          sf_lm_work *w)
{
    const int nc = pb->nc, np = pb->np, nnz = pb->nnz;
    double wss = 0.0;
    int i, p;
    zero(w->U, (size_t)nc * nc);
    zero(w->W, (size_t)nc * 3 * np);
    zero(w->V, (size_t)9 * np);
    zero(w->gc, (size_t)nc);
    zero(w->gp, (size_t)3 * np);
    for (i = 0; i < pb->nf; ++i) {
        const int *idx = pb->cam_index + (size_t)i * nnz;
        for (p = 0; p < np; ++p) {
            size_t k = (size_t)i * np + p;
            const double *r = w->r + 2 * k;
            const double *jc = w->Jc + k * 2 * nnz; /* rows 0 and 1, nnz columns each */
            const double *jp = w->Jp + k * 6;
            double s = r[0] * r[0] + r[1] * r[1];
            double wt;
            double *V = w->V + 9 * (size_t)p, *gp = w->gp + 3 * (size_t)p;
            int a, b;
            if (!observed(pb, k)) {
                w->weight[k] = 0.0; /* a missing observation adds nothing */
                continue;
            }
            wt = loss_weight(loss, s);
            w->weight[k] = wt;
            wss += wt * s;
            for (a = 0; a < 3; ++a) {
                gp[a] += wt * (jp[a] * r[0] + jp[3 + a] * r[1]);
                for (b = 0; b < 3; ++b) V[3 * a + b] += wt * (jp[a] * jp[b] + jp[3 + a] * jp[3 + b]);
            }
            for (a = 0; a < nnz; ++a) {
                int ia = idx[a];
                double j0 = jc[a], j1 = jc[nnz + a];
                if (ia < 0) continue;
                w->gc[ia] += wt * (j0 * r[0] + j1 * r[1]);
                for (b = 0; b < nnz; ++b) {
                    int ib = idx[b];
                    if (ib < 0) continue;
                    w->U[(size_t)ib * nc + ia] += wt * (j0 * jc[b] + j1 * jc[nnz + b]);
                }
                for (b = 0; b < 3; ++b)
                    w->W[(size_t)(3 * p + b) * nc + ia] += wt * (j0 * jp[b] + j1 * jp[3 + b]);
            }
        }
    }
    return wss;
}

/* Marquardt's scaling: the diagonal of J^T w J, floored so that a parameter
 * the data barely see still gets a positive damping. */
static void scaling_diagonal(const sf_lm_problem *pb, sf_lm_work *w)
{
    const int nc = pb->nc, np = pb->np;
    double dmax = 0.0, floor_v;
    int j, p, a;
    for (j = 0; j < nc; ++j) dmax = fmax(dmax, w->U[(size_t)j * nc + j]);
    for (p = 0; p < np; ++p)
        for (a = 0; a < 3; ++a) dmax = fmax(dmax, w->V[9 * (size_t)p + 4 * a]);
    floor_v = fmax(dmax * LM_DIAG_FLOOR, DBL_MIN);
    for (j = 0; j < nc; ++j) w->Dc[j] = fmax(w->U[(size_t)j * nc + j], floor_v);
    for (p = 0; p < np; ++p)
        for (a = 0; a < 3; ++a) w->Dp[3 * p + a] = fmax(w->V[9 * (size_t)p + 4 * a], floor_v);
}

/* MINPACK's gradient test: the largest cosine between a column of the
 * weighted Jacobian and the weighted residual. */
static double gradient_cosine(const sf_lm_problem *pb, const sf_lm_work *w, double wss)
{
    const int nc = pb->nc, np = pb->np;
    double m = 0.0, rn = sqrt(wss);
    int j, p, a;
    if (!(rn > 0.0)) return 0.0;
    for (j = 0; j < nc; ++j) {
        double d = w->U[(size_t)j * nc + j];
        if (d > 0.0) m = fmax(m, fabs(w->gc[j]) / (sqrt(d) * rn));
    }
    for (p = 0; p < np; ++p)
        for (a = 0; a < 3; ++a) {
            double d = w->V[9 * (size_t)p + 4 * a];
            if (d > 0.0) m = fmax(m, fabs(w->gp[3 * p + a]) / (sqrt(d) * rn));
        }
    return m;
}

/* Lower Cholesky factor of a symmetric 3x3 (row-major); 0 if not positive definite. */
static int cholesky3(double L[9], const double M[9])
{
    double l00, l10, l11, l20, l21, l22, t;
    if (!(M[0] > 0.0)) return 0;
    l00 = sqrt(M[0]);
    l10 = M[3] / l00;
    l20 = M[6] / l00;
    t = M[4] - l10 * l10;
    if (!(t > 0.0)) return 0;
    l11 = sqrt(t);
    l21 = (M[7] - l20 * l10) / l11;
    t = M[8] - l20 * l20 - l21 * l21;
    if (!(t > 0.0)) return 0;
    l22 = sqrt(t);
    L[0] = l00; L[1] = 0.0; L[2] = 0.0;
    L[3] = l10; L[4] = l11; L[5] = 0.0;
    L[6] = l20; L[7] = l21; L[8] = l22;
    return 1;
}

/* y = L^{-1} b (forward substitution) and y = L^{-T} b (back substitution). */
static void lower_solve3(double y[3], const double L[9], const double b[3])
{
    y[0] = b[0] / L[0];
    y[1] = (b[1] - L[3] * y[0]) / L[4];
    y[2] = (b[2] - L[6] * y[0] - L[7] * y[1]) / L[8];
}

static void lower_t_solve3(double y[3], const double L[9], const double b[3])
{
    y[2] = b[2] / L[8];
    y[1] = (b[1] - L[7] * y[2]) / L[4];
    y[0] = (b[0] - L[3] * y[1] - L[6] * y[2]) / L[0];
}

/* The damped step (dc, dp) by the Schur complement of the point blocks
 * (top of file). SUBSFM_ERR_RANK_DEFICIENT when a damped block is not
 * positive definite (the caller raises the damping). */
static subsfm_status damped_step(const sf_lm_problem *pb, double mu, sf_lm_work *w)
{
    const int nc = pb->nc, np = pb->np;
    subsfm_status st;
    int p, j, a;
    for (p = 0; p < np; ++p) {
        double M[9], *L = w->L + 9 * (size_t)p, y[3];
        for (a = 0; a < 9; ++a) M[a] = w->V[9 * (size_t)p + a];
        for (a = 0; a < 3; ++a) M[4 * a] += mu * w->Dp[3 * p + a];
        if (!cholesky3(L, M)) return SUBSFM_ERR_RANK_DEFICIENT;
        lower_solve3(w->h + 3 * p, L, w->gp + 3 * p);
        /* row c of A_p solves L a = (row c of W_p)^T */
        for (j = 0; j < nc; ++j) {
            double b[3];
            for (a = 0; a < 3; ++a) b[a] = w->W[(size_t)(3 * p + a) * nc + j];
            lower_solve3(y, L, b);
            for (a = 0; a < 3; ++a) w->A[(size_t)(3 * p + a) * nc + j] = y[a];
        }
    }
    if (nc > 0) {
        size_t e, ncc = (size_t)nc * nc;
        for (e = 0; e < ncc; ++e) w->S[e] = w->U[e];
        for (j = 0; j < nc; ++j) {
            w->S[(size_t)j * nc + j] += mu * w->Dc[j];
            w->rhs[j] = -w->gc[j];
        }
        sf_gemm('N', 'T', nc, nc, 3 * np, -1.0, w->A, nc, w->A, nc, 1.0, w->S, nc);
        sf_gemm('N', 'N', nc, 1, 3 * np, 1.0, w->A, nc, w->h, 3 * np, 1.0, w->rhs, nc);
        st = sf_cholesky(nc, w->S, nc);
        if (st != SUBSFM_OK) return st;
        st = sf_cholesky_solve(nc, 1, w->S, nc, w->rhs, nc);
        if (st != SUBSFM_OK) return st;
        for (j = 0; j < nc; ++j) w->dc[j] = w->rhs[j];
    }
    for (p = 0; p < np; ++p) {
        double b[3];
        for (a = 0; a < 3; ++a) {
            double s = w->h[3 * p + a];
            for (j = 0; j < nc; ++j) s += w->A[(size_t)(3 * p + a) * nc + j] * w->dc[j];
            b[a] = -s;
        }
        lower_t_solve3(w->dp + 3 * p, w->L + 9 * (size_t)p, b);
    }
    return SUBSFM_OK;
}

/* Decrease of the quadratic model: mu dx^T D dx - g^T dx (both terms >= 0). */
static double predicted_decrease(const sf_lm_problem *pb, double mu, const sf_lm_work *w)
{
    double dd = 0.0, gd = 0.0;
    int j;
    for (j = 0; j < pb->nc; ++j) {
        dd += w->Dc[j] * w->dc[j] * w->dc[j];
        gd += w->gc[j] * w->dc[j];
    }
    for (j = 0; j < 3 * pb->np; ++j) {
        dd += w->Dp[j] * w->dp[j] * w->dp[j];
        gd += w->gp[j] * w->dp[j];
    }
    /* Model cost |r + J dx|^2 = C + 2 g^T dx + dx^T H dx with (H + mu D) dx = -g. */
    return mu * dd - gd;
}

subsfm_status sf_lm_run(sf_lm_result *res, double *cost_history, const sf_lm_problem *pb,
                        const sf_lm_loss *loss, const subsfm_refine_options *opts, sf_lm_work *w)
{
    const size_t nobs = (size_t)pb->nf * pb->np;
    double *x = w->state_a, *xn = w->state_b;
    double cost, mu = opts->initial_damping, nu = 2.0;
    int relinearize = 1, it, stop = 0;
    subsfm_status st;

    if (pb->residuals(pb->ctx, x, w->r) != 0) return SUBSFM_ERR_POINT_AT_INFINITY;
    cost = robust_cost(pb, loss, w->r, nobs);
    if (!isfinite(cost)) return SUBSFM_ERR_POINT_AT_INFINITY;
    res->initial_cost = cost;
    res->accepted = 0;
    res->iterations = 0;
    if (cost_history != NULL) cost_history[0] = cost;

    for (it = 0; it < opts->max_iterations && !stop; ++it) {
        double cost_new, pred, size;
        if (relinearize) {
            double wss;
            st = pb->linearize(pb->ctx, x, w->r, w->Jc, w->Jp);
            if (st != SUBSFM_OK) return st;
            wss = accumulate_normal_equations(pb, loss, w);
            scaling_diagonal(pb, w);
            relinearize = 0;
            if (cost == 0.0 || gradient_cosine(pb, w, wss) <= opts->gradient_tolerance) {
                stop = SUBSFM_REFINE_STOP_GRADIENT;
                break;
            }
        }
        res->iterations = it + 1;
        st = damped_step(pb, mu, w);
        if (st == SUBSFM_ERR_RANK_DEFICIENT || st == SUBSFM_ERR_LAPACK) {
            /* Not positive definite at this damping: raise it, as for a rejected step. */
            cost_new = HUGE_VAL;
            size = HUGE_VAL;
        } else if (st != SUBSFM_OK) {
            return st;
        } else {
            size = pb->retract(pb->ctx, xn, x, w->dc, w->dp);
            cost_new = pb->residuals(pb->ctx, xn, w->r_new) != 0 ? HUGE_VAL
                                                                  : robust_cost(pb, loss, w->r_new, nobs);
        }
        pred = isfinite(cost_new) ? predicted_decrease(pb, mu, w) : 0.0;
        if (isfinite(cost_new) && cost_new < cost) {
            double rho = pred > 0.0 ? (cost - cost_new) / pred : 1.0, t = 2.0 * rho - 1.0;
            double decrease = cost - cost_new, *tmp = x;
            x = xn;
            xn = tmp;
            mu *= fmax(1.0 / 3.0, 1.0 - t * t * t);
            nu = 2.0;
            relinearize = 1;
            res->accepted++;
            if (decrease <= opts->function_tolerance * cost) stop = SUBSFM_REFINE_STOP_COST;
            cost = cost_new;
            if (size <= opts->step_tolerance) stop = SUBSFM_REFINE_STOP_STEP;
        } else {
            if (size <= opts->step_tolerance) stop = SUBSFM_REFINE_STOP_STEP;
            mu *= nu;
            nu *= 2.0;
            if (mu > LM_MU_MAX) stop = SUBSFM_REFINE_STOP_NO_DECREASE;
        }
        if (cost_history != NULL) cost_history[it + 1] = cost;
    }
    res->final_cost = cost;
    res->state = x;
    res->termination = stop ? stop : SUBSFM_REFINE_STOP_MAX_ITERATIONS;
    return stop ? SUBSFM_OK : SUBSFM_NOT_CONVERGED;
}
