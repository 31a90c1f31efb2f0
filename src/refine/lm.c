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
 * the reduced camera system, formed over the observations point by point
 * (lm_schur.c) and solved by Cholesky. The damping mu
 * follows Nielsen's rule: after an accepted step with gain ratio rho,
 * mu *= max(1/3, 1 - (2 rho - 1)^3); after a rejected one mu *= nu, nu *= 2.
 *
 * Chord steps (the simplified Newton method; Ortega and Rheinboldt, Iterative
 * solution of nonlinear equations in several variables, 7.1): once an
 * accepted step has lowered the cost by less than LM_CHORD_DECREASE of it,
 * with a gain ratio of at least LM_CHORD_GAIN, the Jacobian moves little from
 * one iterate to the next, and the next step solves with the system factored
 * at the last damped step (L_p, G_k and the Cholesky factor of S) for the
 * gradient at the new iterate, J(x)^T r(x) (its Jc in the point elimination's
 * right-hand side and back-substitution): a Jacobian, a gradient and the
 * triangular solves instead of a new Schur complement and factorisation.
 * The step vanishes where the gradient does, so the minimum is the same; near
 * it Gauss-Newton itself converges linearly (docs/refine.md, Limits), and the
 * older factor adds only its drift. Another chord step follows only while each
 * lowers the cost by at most LM_CHORD_RATE of the decrease before it; a chord
 * step that does not lower the cost is followed by a damped step at the same
 * iterate (the Jacobian already there). Issue 12: 20 x 8 from the small-baseline
 * solve 2.86M -> 1.87M instructions, 7 -> 8 attempts, the same cost to 2e-14.
 *
 * Statistical stop (subsfm_refine_options.uncertainty_tolerance, docs/refine.md).
 * For F = |r|^2 with independent residual errors of variance sigma^2, the
 * estimate's covariance is C = sigma^2 H^{-1}, H = J^T J, and the Gauss-Newton
 * step dx = -H^{-1} g (g = J^T r) lowers the model by
 *     Delta = g^T H^{-1} g = dx^T H dx = sigma^2 dx^T C^{-1} dx,
 * sigma^2 times the squared length of the step left in the metric of the
 * estimate's own uncertainty; by Cauchy-Schwarz |dx_j| <= sqrt(Delta / sigma^2)
 * sqrt(C_jj), so Delta <= tol^2 sigma^2 puts every unknown within tol standard
 * errors of the model's minimum. sigma^2 is estimated as F / (2 n_obs - nc -
 * 3 np), the chi^2 mean (its standard deviation, sqrt(2 dof) sigma^2, is far
 * above tol^2 sigma^2: such a decrease is invisible in the cost's own noise).
 * The test is made on an accepted step whose gain ratio shows the quadratic
 * model holds (>= LM_MODEL_GAIN), on the cost's excess over the minimum before
 * the step: for a damped step its predicted decrease (Delta's but for the
 * damping, small there); a chord step predicts only what its older factor sees
 * (100 x 30 scenes: chord steps from 0.13 and 0.17 standard errors predicted
 * less than 0.1^2 sigma^2 and reached 0.09 and 0.12), so for a chord step the
 * excess comes from the chain's contraction: with c = decrease / the previous
 * chord step's decrease (linear convergence), excess = decrease / (1 - c),
 * trusted for a fast chain only (c <= LM_CHORD_RATE: a slowing chain, 0.51
 * then 0.72 of the excess per step on a 100 x 30 scene, made c = 0.29 read
 * 0.006 sigma^2 for 0.015); the first chord step of a chain does not stop
 * the solver. The step is taken, so the result is nearer still (by c). Noise-free data stop only
 * at the other tests: there Delta is the whole cost, never below tol^2 F / dof.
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
#include <stddef.h>

/* A damping this large relative to diag(J^T J) moves nothing: no decrease. */
#define LM_MU_MAX 1e20
/* Chord steps (top of file): after an accepted step that lowered the cost by
 * at most LM_CHORD_DECREASE of it with a gain ratio >= LM_CHORD_GAIN; a chord
 * step follows a chord step that lowered the cost by at most LM_CHORD_RATE of
 * the previous decrease. Chosen on bench_refine's problems (callgrind): 1e-3
 * and 1e-2 the same for the calibrated ones, 0.2 for the rate took 12
 * attempts instead of 8 at 20 x 8 from the small-baseline solve. */
#define LM_CHORD_DECREASE 1e-2
#define LM_CHORD_GAIN 0.75
#define LM_CHORD_RATE 0.05
/* The statistical stop (top of file) trusts a step's predicted decrease
 * when its gain ratio is at least this. */
#define LM_MODEL_GAIN 0.75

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
    opts->uncertainty_tolerance = 0.1;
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

/* The published layouts of subsfm_refine_options: the first (ends with
 * initial_damping), uncertainty_tolerance appended (the current one). */
static const size_t refine_option_layouts[2] = { offsetof(subsfm_refine_options, uncertainty_tolerance),
                                                 sizeof(subsfm_refine_options) };

static int nonnegative_finite(double v) { return isfinite(v) && v >= 0.0; }
static int positive_finite(double v) { return isfinite(v) && v > 0.0; }

subsfm_status sf_refine_read_options(subsfm_refine_options *out, const subsfm_refine_options *opts)
{
    subsfm_refine_options defaults;
    subsfm_status st;
    subsfm_refine_options_init(out);
    if (opts == NULL) return SUBSFM_OK;
    subsfm_refine_options_init(&defaults);
    st = sf_options_adopt_layouts(out, &defaults, opts, refine_option_layouts, 2);
    if (st != SUBSFM_OK) return st;
    if (out->max_iterations < 0 || !nonnegative_finite(out->function_tolerance) ||
        !nonnegative_finite(out->step_tolerance) || !nonnegative_finite(out->gradient_tolerance) ||
        out->loss < SUBSFM_LOSS_NONE || out->loss > SUBSFM_LOSS_CAUCHY ||
        !positive_finite(out->loss_scale_px) || !positive_finite(out->focal_px) ||
        (out->planar != 0 && out->planar != 1) || !positive_finite(out->initial_damping) ||
        !nonnegative_finite(out->uncertainty_tolerance))
        return SUBSFM_ERR_BAD_OPTION;
    return SUBSFM_OK;
}

subsfm_status sf_refine_check_report(const subsfm_refine_report *report)
{
    if (report == NULL) return SUBSFM_OK;
    if (report->struct_size != sizeof(subsfm_refine_report)) return SUBSFM_ERR_BAD_STRUCT_SIZE;
    return SUBSFM_OK;
}

int sf_refine_fits_scaled(const double *v, size_t n, int e)
{
    double big = 0.0;
    size_t k;
    for (k = 0; k < n; ++k) big = fmax(big, fabs(v[k]));
    return isfinite(ldexp(big, e)); /* |v| 2^e grows with |v| */
}

void sf_refine_scale_pow2(double *out, const double *in, size_t n, int e)
{
    size_t k;
    if (e >= -1000 && e <= 1000) {
        /* a product with a power of two rounds as ldexp does (exactly, unless
         * the result leaves the normal range): the same bits, without a
         * library call per entry */
        const double f = ldexp(1.0, e);
        for (k = 0; k < n; ++k) out[k] = in[k] * f;
    } else {
        for (k = 0; k < n; ++k) out[k] = ldexp(in[k], e);
    }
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

void sf_lm_layout(sf_arena *a, int nf, int np, size_t n_obs, int nc, int nnz, size_t state_len,
                  sf_lm_work *w)
{
    int ov = 0;
    size_t ncc = sf_size_mul((size_t)nc, (size_t)nc, &ov);
    size_t n3 = sf_size_mul(3, (size_t)np, &ov);
    size_t slots = sf_size_mul((size_t)nf, (size_t)nnz, &ov);
    size_t blocks = sf_size_mul3((size_t)nf, (size_t)nf + 1, (size_t)nnz * nnz, &ov) / 2;
    if (ov) a->overflow = 1;
    w->state_a = sf_arena_doubles(a, state_len);
    w->state_b = sf_arena_doubles(a, state_len);
    w->r = sf_arena_doubles(a, sf_size_mul(n_obs, 2, &a->overflow));
    w->r_new = sf_arena_doubles(a, sf_size_mul(n_obs, 2, &a->overflow));
    w->weight = sf_arena_doubles(a, n_obs);
    w->Jc = sf_arena_doubles(a, sf_size_mul3(n_obs, 2, (size_t)nnz, &a->overflow));
    w->Jp = sf_arena_doubles(a, sf_size_mul(n_obs, 6, &a->overflow));
    w->G = sf_arena_doubles(a, sf_size_mul(n_obs, 6, &a->overflow));
    w->V = sf_arena_doubles(a, sf_size_mul(9, (size_t)np, &a->overflow));
    w->L = sf_arena_doubles(a, sf_size_mul(9, (size_t)np, &a->overflow));
    w->gp = sf_arena_doubles(a, n3);
    w->Dp = sf_arena_doubles(a, n3);
    w->h = sf_arena_doubles(a, n3);
    w->dp = sf_arena_doubles(a, n3);
    w->gcb = sf_arena_doubles(a, slots);
    w->ucb = sf_arena_doubles(a, slots);
    w->dcb = sf_arena_doubles(a, slots);
    w->rhsb = sf_arena_doubles(a, slots);
    w->Sb = sf_arena_doubles(a, blocks);
    w->Ub = sf_arena_doubles(a, sf_size_mul3((size_t)nf, (size_t)nnz, (size_t)nnz, &a->overflow));
    w->panel = sf_arena_doubles(a, sf_size_mul3((size_t)nc, 3, SF_LM_PANEL_POINTS, &a->overflow));
    w->S = sf_arena_doubles(a, ncc);
    w->gc = sf_arena_doubles(a, (size_t)nc);
    w->Dc = sf_arena_doubles(a, (size_t)nc);
    w->Uc = sf_arena_doubles(a, (size_t)nc);
    w->dc = sf_arena_doubles(a, (size_t)nc);
    w->rhs = sf_arena_doubles(a, (size_t)nc);
    w->free_cam = sf_arena_ints(a, (size_t)nf);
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

/* sum rho(s) over the observations made. */
static double robust_cost(const sf_lm_loss *l, const double *r, size_t nobs)
{
    double c = 0.0;
    size_t k;
    for (k = 0; k < nobs; ++k) c += loss_value(l, r[2 * k] * r[2 * k] + r[2 * k + 1] * r[2 * k + 1]);
    return c;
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
        double d = w->Uc[j];
        if (d > 0.0) m = fmax(m, fabs(w->gc[j]) / (sqrt(d) * rn));
    }
    for (p = 0; p < np; ++p)
        for (a = 0; a < 3; ++a) {
            double d = w->V[9 * (size_t)p + 4 * a];
            if (d > 0.0) m = fmax(m, fabs(w->gp[3 * p + a]) / (sqrt(d) * rn));
        }
    return m;
}

/* A camera moves when one of its slots is an unknown. */
static void mark_free_cameras(const sf_lm_problem *pb, sf_lm_work *w)
{
    int i, a;
    for (i = 0; i < pb->nf; ++i) {
        w->free_cam[i] = 0;
        for (a = 0; a < pb->nnz; ++a)
            if (pb->cam_index[(size_t)i * pb->nnz + a] >= 0) w->free_cam[i] = 1;
    }
}

/* 1 when no two camera slots share an unknown (the planar normal's do). */
static int slots_injective(const sf_lm_problem *pb)
{
    const int n = pb->nf * pb->nnz;
    int a, b;
    for (a = 0; a < n; ++a)
        for (b = a + 1; b < n && pb->cam_index[a] >= 0; ++b)
            if (pb->cam_index[b] == pb->cam_index[a]) return 0;
    return 1;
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
    const size_t nobs = pb->obs->n_obs;
    double *x = w->state_a, *xn = w->state_b;
    double cost, mu = opts->initial_damping, nu = 2.0;
    double last_decrease = HUGE_VAL, mu_factored = mu;
    /* the statistical stop's sigma^2 = cost / dof and its bound tol^2 sigma^2 */
    const double dof = 2.0 * (double)nobs - (double)pb->nc - 3.0 * (double)pb->np;
    const double tol2 = opts->uncertainty_tolerance * opts->uncertainty_tolerance;
    const int statistical = pb->statistical_stop && loss->type == SUBSFM_LOSS_NONE && tol2 > 0.0 &&
                            dof > 0.0;
    int relinearize = 1, it, stop = 0, chord = 0, chord_chain = 0; /* chord_chain: the last accepted step a chord step */
    subsfm_status st;

    mark_free_cameras(pb, w);
    w->dense = pb->obs->n_obs == (size_t)pb->nf * pb->np && sf_lm_panels_cheaper(pb);
    w->injective = slots_injective(pb);
    if (pb->residuals(pb->ctx, x, w->r) != 0) return SUBSFM_ERR_POINT_AT_INFINITY;
    cost = robust_cost(loss, w->r, nobs);
    if (!isfinite(cost)) return SUBSFM_ERR_POINT_AT_INFINITY;
    res->initial_cost = cost;
    res->accepted = 0;
    res->iterations = 0;
    if (cost_history != NULL) cost_history[0] = cost;

    for (it = 0; it < opts->max_iterations && !stop; ++it) {
        double cost_new, pred, size;
        if (relinearize) {
            double wss;
            st = pb->linearize(pb->ctx, x, w->Jc, w->Jp); /* w->r: the residuals at x */
            if (st != SUBSFM_OK) return st;
            wss = sf_lm_normal_equations(pb, loss, chord, w);
            relinearize = 0;
            if (cost == 0.0 || gradient_cosine(pb, w, wss) <= opts->gradient_tolerance) {
                stop = SUBSFM_REFINE_STOP_GRADIENT;
                break;
            }
        }
        res->iterations = it + 1;
        if (chord) {
            st = sf_lm_chord_step(pb, w);
        } else {
            st = sf_lm_damped_step(pb, mu, w);
            mu_factored = mu;
        }
        if (st == SUBSFM_ERR_RANK_DEFICIENT || st == SUBSFM_ERR_LAPACK) {
            /* Not positive definite at this damping: raise it, as for a rejected step. */
            cost_new = HUGE_VAL;
            size = HUGE_VAL;
        } else if (st != SUBSFM_OK) {
            return st;
        } else {
            size = pb->retract(pb->ctx, xn, x, w->dc, w->dp);
            cost_new = pb->residuals(pb->ctx, xn, w->r_new) != 0 ? HUGE_VAL
                                                                  : robust_cost(loss, w->r_new, nobs);
        }
        pred = isfinite(cost_new) ? predicted_decrease(pb, mu_factored, w) : 0.0;
        if (isfinite(cost_new) && cost_new < cost) {
            double rho = pred > 0.0 ? (cost - cost_new) / pred : 1.0, t = 2.0 * rho - 1.0;
            double decrease = cost - cost_new, *tmp = x;
            /* the cost's excess over the minimum before this step (top of
             * file): a damped step's predicted decrease, or from a chord step's
             * decrease and the chain's rate c = decrease / last one <=
             * LM_CHORD_RATE, decrease / (1 - c); unknown for the first chord
             * step of a chain and for a slow one */
            const double c_rate = decrease / last_decrease;
            const double excess = !chord ? pred
                                  : chord_chain && c_rate <= LM_CHORD_RATE ? decrease / (1.0 - c_rate)
                                                                           : HUGE_VAL;
            x = xn;
            xn = tmp;
            tmp = w->r;            /* the residuals at the new x, for its linearisation */
            w->r = w->r_new;
            w->r_new = tmp;
            mu *= fmax(1.0 / 3.0, 1.0 - t * t * t);
            nu = 2.0;
            relinearize = 1;
            chord_chain = chord;
            chord = pb->chord_steps && rho >= LM_CHORD_GAIN && decrease <= LM_CHORD_DECREASE * cost &&
                    (!chord || decrease <= LM_CHORD_RATE * last_decrease);
            last_decrease = decrease;
            res->accepted++;
            if (decrease <= opts->function_tolerance * cost) stop = SUBSFM_REFINE_STOP_COST;
            cost = cost_new;
            if (size <= opts->step_tolerance) stop = SUBSFM_REFINE_STOP_STEP;
            if (!stop && statistical && rho >= LM_MODEL_GAIN && excess <= tol2 * cost / dof)
                stop = SUBSFM_REFINE_STOP_UNCERTAINTY;
        } else if (chord) {
            /* the factored system no longer models the cost: a damped step at x */
            chord = 0;
            chord_chain = 0;
            sf_lm_normal_equations(pb, loss, 0, w);
        } else {
            if (size <= opts->step_tolerance) stop = SUBSFM_REFINE_STOP_STEP;
            /* MINPACK's test on a rejected step: the model predicts, and the trial
             * shows, a change of at most function_tolerance of the cost. At a
             * minimum rounding rejects every step, and without this test the
             * damping would be raised until the step test or LM_MU_MAX (8
             * attempts from a converged planar start, issue 12) */
            if (!stop && isfinite(cost_new) && pred <= opts->function_tolerance * cost &&
                fabs(cost_new - cost) <= opts->function_tolerance * cost)
                stop = SUBSFM_REFINE_STOP_COST;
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
