/* fuzz_refine.c - the harness over both refinements (fuzz_entry_points.c
 * says what is asserted): the calibrated one with and without a visibility
 * mask, start R / T / Z / X / normal corrupted, and the projective one, start
 * P / X and the pixels corrupted. */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "fuzz_common.h"

/* ---- calibrated refinement ---------------------------------------------- */

/* A visibility mask for subsfm_refine_solve_visible(): a fraction miss/8 of the
 * entries missing, then maybe one entry broken (frame 0 unobserved, or not 0/1);
 * with nan_fill the unobserved entries of x become NaN (never read). */
static void draw_visibility(reader *r, unsigned char *vis, double *x, int nf, int np, int nan_fill)
{
    unsigned miss = take_byte(r) % 6, brk = take_byte(r), at = take_byte(r);
    size_t k, nobs = (size_t)nf * np;
    for (k = 0; k < nobs; ++k) vis[k] = (unsigned char)(k < (size_t)np || take_byte(r) % 8 >= miss);
    if (brk % 16 == 0) vis[at % np] = 0;
    if (brk % 16 == 1) vis[at % nobs] = (unsigned char)(2 + brk / 16);
    if (nan_fill)
        for (k = 0; k < nobs; ++k)
            if (!vis[k]) x[2 * k] = x[2 * k + 1] = NAN;
}

/* The start values of a calibrated refinement beyond R, T, Z: points X
 * (may be NULL) and a plane normal (may be NULL). */
typedef struct start_extra { const double *X, *normal; } start_extra;

/* subsfm_refine_solve(), or subsfm_refine_solve_visible() when vis is not NULL. */
static int refine_call(double *R, double *T, double *Z, double *Xo, subsfm_refine_report *rep, const double *x,
                       const unsigned char *vis, const double *Rt, const double *Tt, const double *Zt,
                       start_extra se, int nf, int np, const subsfm_refine_options *o, void *ws, size_t bytes)
{
    if (vis == NULL) {
        fuzz_count(FE_REFINE_SOLVE);
        return subsfm_refine_solve(R, T, Z, Xo, NULL, rep, NULL, x, Rt, Tt, Zt, se.X, se.normal, nf, np, o, ws,
                                   bytes);
    }
    fuzz_count(FE_REFINE_VISIBLE);
    return subsfm_refine_solve_visible(R, T, Z, Xo, NULL, rep, NULL, x, vis, Rt, Tt, Zt, se.X, se.normal, nf,
                                       np, o, ws, bytes);
}

/* rho(s) of the refinements' losses with scale c (include/subsfm.h, refine). */
static double robust_rho(int loss, double s, double c)
{
    if (loss == SUBSFM_LOSS_HUBER) return s <= c * c ? s : 2.0 * c * sqrt(s) - c * c;
    if (loss == SUBSFM_LOSS_CAUCHY) return c * c * log1p(s / (c * c));
    return s;
}

/* The refinements' accuracy contract: report->final_cost is the cost of the
 * returned cameras and points (to 1e-9 of the start cost) and not above
 * report->initial_cost. */
static void cost_contract(const char *who, double cost, const subsfm_refine_report *rep)
{
    if (rep->final_cost <= rep->initial_cost && fabs(cost - rep->final_cost) <= 1e-9 * rep->initial_cost + 1e-300)
        return;
    fail(who, SUBSFM_OK);
}

/* 0, or for entries v[0], v[stride], .. (len of them) beyond 1e150, where
 * a product or sum of two could overflow, the exponent e with max |v_k| 2^-e
 * in [0.5, 1): dividing by 2^e is exact and leaves the projections as they
 * are, and small values keep their bits. */
static int overflow_exponent(const double *v, size_t len, size_t stride)
{
    double big = 0.0;
    size_t k;
    int e;
    for (k = 0; k < len; ++k) big = fmax(big, fabs(v[k * stride]));
    if (!(big > 1e150)) return 0;
    frexp(big, &e);
    return e;
}

/* Cost of calibrated R[nf][3][3], T[nf][3], X[np][3] against x (frame 0
 * included, as I and 0), over the observed entries. The projections do not
 * change when T and X are scaled together, and a start near DBL_MAX keeps
 * its units: then both are divided by a power of two first (as the solver
 * does), so that X - T cannot overflow. */
static double calibrated_cost(const double *R, const double *T, const double *X, const double *x,
                              const unsigned char *vis, int nf, int np, const subsfm_refine_options *o)
{
    const double c = o->loss_scale_px / o->focal_px;
    const int eT = overflow_exponent(T, (size_t)nf * 3, 1), eX = overflow_exponent(X, (size_t)np * 3, 1);
    const int e = eT > eX ? eT : eX;
    double cost = 0.0;
    int i, p, a, b;
    for (i = 0; i < nf; ++i)
        for (p = 0; p < np; ++p) {
            double w[3], d[3], ex, ey;
            const double *u = x + ((size_t)i * np + p) * 2;
            if (vis != NULL && !vis[(size_t)i * np + p]) continue;
            for (a = 0; a < 3; ++a) d[a] = ldexp(X[3 * p + a], -e) - (i == 0 ? 0.0 : ldexp(T[3 * i + a], -e));
            for (a = 0; a < 3; ++a) {
                w[a] = 0.0;
                for (b = 0; b < 3; ++b) w[a] += (i == 0 ? (a == b) : R[9 * i + 3 * a + b]) * d[b];
            }
            ex = w[0] / w[2] - u[0];
            ey = w[1] / w[2] - u[1];
            cost += robust_rho(o->loss, ex * ex + ey * ey, c);
        }
    return cost;
}

void fuzz_refine(reader *r)
{
    subsfm_sb_scene_options so;
    subsfm_refine_options o;
    subsfm_refine_report rep;
    int nf = 2 + take_byte(r) % 6, np = 1 + take_byte(r) % 30, st;
    unsigned mask_mode = take_byte(r) % 3; /* 0: dense entry point; 1, 2: a mask (2: NaN where unobserved) */
    size_t nx, bytes = 0;
    double *x, *Rt, *Tt, *Zt, *R, *T, *Z, *Xo, *copy, Xs[3 * 30], normal[3] = { 0.0, 0.0, 1.0 };
    start_extra se = { NULL, NULL };
    unsigned char *vis = NULL, *vis_copy = NULL;
    void *ws;

    subsfm_sb_scene_options_init(&so);
    so.nf = nf;
    so.np = np;
    so.noise_px = (take_byte(r) % 3) * 0.5;
    so.seed = take_byte(r);
    nx = (size_t)nf * np * 2;
    if (generate_sb_scene(&so, &x, &Rt, &Tt, &Zt) != SUBSFM_OK) goto done;
    corrupt(r, x, nx, 2);
    corrupt(r, Rt, (size_t)nf * 9, 9); /* start rotations (projected to the nearest rotation) */
    corrupt(r, Tt, (size_t)nf * 3, 3);
    corrupt(r, Zt, (size_t)np, 0);
    if (take_byte(r) & 1) { /* start points given (then Z is ignored) */
        int p;
        for (p = 0; p < np; ++p) {
            Xs[3 * p] = Zt[p] * x[2 * p];
            Xs[3 * p + 1] = Zt[p] * x[2 * p + 1];
            Xs[3 * p + 2] = Zt[p];
        }
        corrupt(r, Xs, (size_t)np * 3, 3);
        se.X = Xs;
    }
    if (take_byte(r) & 1) { /* a start plane normal (planar option) */
        corrupt(r, normal, 3, 0);
        se.normal = normal;
    }
    if (mask_mode != 0) {
        vis = malloc((size_t)nf * np);
        vis_copy = malloc((size_t)nf * np);
        draw_visibility(r, vis, x, nf, np, mask_mode == 2);
        memcpy(vis_copy, vis, (size_t)nf * np);
    }
    subsfm_refine_options_init(&o);
    switch (take_byte(r) % 6) {
    case 0: o.loss = (int)take_byte(r) % 5 - 1; o.loss_scale_px = special_value(take_byte(r)); break;
    case 1: o.planar = (int)take_byte(r) % 3; break;
    case 2: o.max_iterations = (int)take_byte(r) % 30 - 2; break;
    case 3: o.initial_damping = special_value(take_byte(r)); break;
    default: break;
    }
    o.focal_px = 250.0;
    fuzz_count(FE_REFINE_WORKSPACE);
    st = subsfm_refine_workspace_size(&bytes, nf, np, &o);
    check_status_known(st);
    if (st == SUBSFM_OK) {
        size_t nin = nx + (size_t)nf * 12 + (size_t)np;
        double extra_copy[3 * 30 + 3];
        memcpy(extra_copy, Xs, sizeof Xs < sizeof extra_copy ? sizeof Xs : sizeof extra_copy);
        memcpy(extra_copy + 3 * 30, normal, sizeof normal);
        copy = malloc(nin * sizeof(double));
        memcpy(copy, x, nx * sizeof *x);
        memcpy(copy + nx, Rt, (size_t)nf * 9 * sizeof *Rt);
        memcpy(copy + nx + (size_t)nf * 9, Tt, (size_t)nf * 3 * sizeof *Tt);
        memcpy(copy + nx + (size_t)nf * 12, Zt, (size_t)np * sizeof *Zt);
        ws = malloc(bytes);
        R = sentinel_buffer((size_t)nf * 9 * sizeof(double));
        T = sentinel_buffer((size_t)nf * 3 * sizeof(double));
        Z = sentinel_buffer((size_t)np * sizeof(double));
        Xo = sentinel_buffer((size_t)np * 3 * sizeof(double));
        subsfm_refine_report_init(&rep);
        memset(ws, 0x00, bytes);
        arm();
        st = refine_call(R, T, Z, Xo, &rep, x, vis, Rt, Tt, Zt, se, nf, np, &o, ws, bytes);
        disarm();
        check_status_known(st);
        if (st >= 0) {
            double *R2 = malloc((size_t)nf * 9 * sizeof(double)), *T2 = malloc((size_t)nf * 3 * sizeof(double));
            double *Z2 = malloc((size_t)np * sizeof(double));
            int st2;
            memset(ws, 0xA5, bytes);
            arm();
            st2 = refine_call(R2, T2, Z2, NULL, NULL, x, vis, Rt, Tt, Zt, se, nf, np, &o, ws, bytes);
            disarm();
            if (st2 != st || memcmp(R, R2, (size_t)nf * 9 * sizeof(double)) != 0 ||
                memcmp(T, T2, (size_t)nf * 3 * sizeof(double)) != 0 || memcmp(Z, Z2, (size_t)np * sizeof(double)) != 0)
                fail("refine result depends on the workspace contents", st2);
            free(R2); free(T2); free(Z2);
        }
        if (memcmp(copy, x, nx * sizeof *x) != 0 || memcmp(copy + nx, Rt, (size_t)nf * 9 * sizeof *Rt) != 0 ||
            memcmp(copy + nx + (size_t)nf * 9, Tt, (size_t)nf * 3 * sizeof *Tt) != 0 ||
            memcmp(copy + nx + (size_t)nf * 12, Zt, (size_t)np * sizeof *Zt) != 0 ||
            (vis != NULL && memcmp(vis, vis_copy, (size_t)nf * np) != 0) ||
            memcmp(extra_copy, Xs, sizeof Xs) != 0 || memcmp(extra_copy + 3 * 30, normal, sizeof normal) != 0)
            fail("refine modified its input", st);
        if (st < 0) {
            if (!untouched(R, (size_t)nf * 9 * sizeof(double)) || !untouched(T, (size_t)nf * 3 * sizeof(double)) ||
                !untouched(Z, (size_t)np * sizeof(double)) || !untouched(Xo, (size_t)np * 3 * sizeof(double)))
                fail("refine wrote outputs on error", st);
        } else if (!finite_all(R, (size_t)nf * 9) || !finite_all(T, (size_t)nf * 3) || !finite_all(Z, (size_t)np) ||
                   !finite_all(Xo, (size_t)np * 3)) {
            fail("refine returned non-finite outputs with a success status", st);
        } else {
            cost_contract("refine: final_cost is not the cost of the returned R, T, X or above initial_cost",
                          calibrated_cost(R, T, Xo, x, vis, nf, np, &o), &rep);
        }
        free(ws); free(R); free(T); free(Z); free(Xo); free(copy);
    }
done:
    free(x); free(Rt); free(Tt); free(Zt); free(vis); free(vis_copy);
}


/* ---- projective refinement ---------------------------------------------- */

/* Cost of P[m][3][4], X[4][n] against the pixels u, over the entries vis
 * marks (NULL: all). pi(P_i X_j) does not change when P_i or X_j is scaled,
 * and the header keeps each at the norm of its start, which may be near
 * DBL_MAX: then it is divided by a power of two before it is multiplied, as
 * the solver does. */
static double projective_cost(const double *P, const double *X, const double *u, const unsigned char *vis,
                              int m, int n, const subsfm_refine_options *o)
{
    double cost = 0.0;
    int i, j, r, c;
    for (i = 0; i < m; ++i) {
        const int eP = overflow_exponent(P + 12 * i, 12, 1);
        for (j = 0; j < n; ++j) {
            const int eX = overflow_exponent(X + j, 4, (size_t)n);
            double y[3], ex, ey;
            const double *uij = u + ((size_t)i * n + j) * 2;
            if (vis != NULL && !vis[(size_t)i * n + j]) continue;
            for (r = 0; r < 3; ++r) {
                y[r] = 0.0;
                for (c = 0; c < 4; ++c)
                    y[r] += ldexp(P[12 * i + 4 * r + c], -eP) * ldexp(X[(size_t)c * n + j], -eX);
            }
            ex = y[0] / y[2] - uij[0];
            ey = y[1] / y[2] - uij[1];
            cost += robust_rho(o->loss, ex * ex + ey * ey, o->loss_scale_px);
        }
    }
    return cost;
}

static int refine_projective_call(double *P, double *X, subsfm_refine_report *rep, const double *u,
                                  const unsigned char *vis, const double *Ps, const double *Xs, int m, int n,
                                  const subsfm_refine_options *o, void *ws, size_t bytes)
{
    if (vis == NULL) {
        fuzz_count(FE_REFINE_PROJ_SOLVE);
        return subsfm_refine_projective_solve(P, X, rep, NULL, u, Ps, Xs, m, n, o, ws, bytes);
    }
    fuzz_count(FE_REFINE_PROJ_VISIBLE);
    return subsfm_refine_projective_solve_visible(P, X, rep, NULL, u, vis, Ps, Xs, m, n, o, ws, bytes);
}

void fuzz_refine_projective(reader *r)
{
    subsfm_proj_scene_options so;
    subsfm_refine_options o;
    subsfm_refine_report rep;
    const int m = 2 + take_byte(r) % 7, n = 4 + take_byte(r) % 36;
    const size_t nu = (size_t)m * n * 2, nP = (size_t)m * 12, nX = (size_t)4 * n;
    double *u = malloc(nu * sizeof(double)), *Ps = malloc(nP * sizeof(double)), *Xs = malloc(nX * sizeof(double));
    double *copy = malloc((nu + nP + nX) * sizeof(double)), *P, *X;
    unsigned char *vis = NULL;
    size_t bytes = 0, k;
    void *ws;
    int st;
    subsfm_proj_scene_options_init(&so);
    so.m = m;
    so.n = n;
    so.seed = take_byte(r);
    so.noise_px = (take_byte(r) % 3) * 0.5;
    fuzz_count(FE_PROJ_SCENE_GENERATE);
    if (subsfm_proj_scene_generate(u, Ps, Xs, &so) != SUBSFM_OK) goto done;
    for (k = 12; k < nP; ++k) Ps[k] *= 1.0 + 1e-3 * (double)((int)(k % 7) - 3); /* a start off the truth */
    for (k = 0; k < 3 * (size_t)n; ++k) Xs[k] += (double)((int)(k % 5) - 2);
    corrupt(r, u, nu, 2);
    corrupt(r, Ps, nP, 12);
    corrupt(r, Xs, nX, 0);
    if (take_byte(r) % 3 == 0) { /* missing observations: subsfm_refine_projective_solve_visible */
        vis = malloc(nu / 2);
        for (k = 0; k < nu / 2; ++k) vis[k] = (unsigned char)(take_byte(r) % 8 != 0);
        if (take_byte(r) % 8 == 0) vis[take_byte(r) % (nu / 2)] = 3; /* not 0 or 1 */
        for (k = 0; k < nu / 2; ++k)
            if (!vis[k]) u[2 * k] = u[2 * k + 1] = NAN; /* never read */
    }
    subsfm_refine_options_init(&o);
    switch (take_byte(r) % 5) {
    case 0: o.loss = (int)take_byte(r) % 5 - 1; o.loss_scale_px = special_value(take_byte(r)); break;
    case 1: o.max_iterations = (int)take_byte(r) % 30 - 2; break;
    case 2: o.initial_damping = special_value(take_byte(r)); break;
    case 3: o.struct_size = take_byte(r); break;
    default: break;
    }
    fuzz_count(FE_REFINE_PROJ_WORKSPACE);
    st = vis ? subsfm_refine_projective_visible_workspace_size(&bytes, vis, m, n, &o)
             : subsfm_refine_projective_workspace_size(&bytes, m, n, &o);
    check_status_known(st);
    if (st != SUBSFM_OK) goto done;
    memcpy(copy, u, nu * sizeof(double));
    memcpy(copy + nu, Ps, nP * sizeof(double));
    memcpy(copy + nu + nP, Xs, nX * sizeof(double));
    ws = malloc(bytes);
    P = sentinel_buffer(nP * sizeof(double));
    X = sentinel_buffer(nX * sizeof(double));
    subsfm_refine_report_init(&rep);
    memset(ws, 0x00, bytes);
    arm();
    st = refine_projective_call(P, X, &rep, u, vis, Ps, Xs, m, n, &o, ws, bytes);
    disarm();
    check_status_known(st);
    if (st >= 0) {
        double *P2 = malloc(nP * sizeof(double)), *X2 = malloc(nX * sizeof(double));
        int st2;
        memset(ws, 0xA5, bytes);
        arm();
        st2 = refine_projective_call(P2, X2, NULL, u, vis, Ps, Xs, m, n, &o, ws, bytes);
        disarm();
        if (st2 != st || memcmp(P, P2, nP * sizeof(double)) != 0 || memcmp(X, X2, nX * sizeof(double)) != 0)
            fail("refine_projective result depends on the workspace contents", st2);
        free(P2); free(X2);
    }
    if (memcmp(copy, u, nu * sizeof(double)) != 0 || memcmp(copy + nu, Ps, nP * sizeof(double)) != 0 ||
        memcmp(copy + nu + nP, Xs, nX * sizeof(double)) != 0)
        fail("refine_projective modified its input", st);
    if (st < 0) {
        if (!untouched(P, nP * sizeof(double)) || !untouched(X, nX * sizeof(double)))
            fail("refine_projective wrote outputs on error", st);
    } else if (!finite_all(P, nP) || !finite_all(X, nX)) {
        fail("refine_projective returned non-finite outputs with a success status", st);
    } else {
        cost_contract("refine_projective: final_cost is not the cost of the returned P, X or above initial_cost",
                      projective_cost(P, X, u, vis, m, n, &o), &rep);
    }
    free(ws); free(P); free(X);
done:
    free(u); free(Ps); free(Xs); free(copy); free(vis);
}
