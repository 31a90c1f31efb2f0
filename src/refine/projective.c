/* projective.c - re-projection error minimisation in pixels for uncalibrated
 * cameras P_i (3x4) and homogeneous points X_j (paper 001's model). Gauge:
 * include/subsfm.h, refine section.
 *
 * Observation (i, j): y = P_i X_j, r = pi(y) - u_ij, P = d pi / dy as in
 * calibrated.c; dr/dP_i[a][b] = P[:, a] X_j[b], dr/dX_j = P P_i. Each P_i and
 * X_j moves in the tangent space of the sphere of its norm, with an
 * orthonormal basis B: the step is B d, followed by renormalisation, whose
 * first-order effect is nil, so J = (dr/dP) B. Basis of P_1: the complement
 * of P_1 and of the 4 gauge directions e e_k^T (e = P_1 C_0, C_0 the centre
 * of camera 0): moving P_1 along e e_k^T is the change of P_1 under the
 * projective maps H = I + C_0 w^T that leave P_0 fixed (P_0 C_0 = 0). */
#include "projective.h"
#include "core/linalg.h"
#include <math.h>

long sf_proj_camera_unknowns(int m) { return 11L * m - 15; }

/* n_obs: the observations a mask marks (m n without one). */
void sf_proj_layout(sf_arena *a, int m, int n, size_t n_obs, sf_proj_slices *s, sf_lm_work *w)
{
    size_t l1 = 0, l2 = 0, state_len;
    int ov = 0;
    if (sf_qr_lwork(12, GAUGE_COLS, &l1) != SUBSFM_OK ||
        sf_qr_apply_lwork('L', 'N', 12, 12, GAUGE_COLS, &l2) != SUBSFM_OK)
        a->overflow = 1;
    s->lwork = l1 > l2 ? l1 : l2;
    state_len = sf_size_add(sf_size_mul(12, (size_t)m, &ov), sf_size_mul(4, (size_t)n, &ov), &ov);
    if (ov) a->overflow = 1;
    s->cam_index = sf_arena_ints(a, sf_size_mul((size_t)m, NNZ_SLOTS, &a->overflow));
    s->order = sf_arena_ints(a, (size_t)n);
    s->expP = sf_arena_ints(a, (size_t)m);
    s->expX = sf_arena_ints(a, (size_t)n);
    s->BP = sf_arena_doubles(a, sf_size_mul((size_t)m, 12 * NNZ_P, &a->overflow));
    s->BX = sf_arena_doubles(a, sf_size_mul((size_t)n, 12, &a->overflow));
    s->gauge = sf_arena_doubles(a, 12 * GAUGE_COLS);
    s->Q = sf_arena_doubles(a, 144);
    s->tau = sf_arena_doubles(a, GAUGE_COLS);
    s->work = sf_arena_doubles(a, s->lwork);
    sf_lm_obs_layout(a, n, n_obs, &s->obs);
    sf_lm_layout(a, m, n, n_obs, (int)sf_proj_camera_unknowns(m), NNZ_SLOTS, state_len, w);
}

subsfm_status sf_proj_check_sizes(int m, int n)
{
    if (m < 2 || n < 1) return SUBSFM_ERR_BAD_SIZE;
    /* the int index limits: a count out of range, not a byte count beyond size_t */
    if (m > 100000 || n > 100000000 || (double)m * n * 2.0 > 2e9) return SUBSFM_ERR_BAD_SIZE;
    if (2L * m * n < sf_proj_camera_unknowns(m) + 3L * n) return SUBSFM_ERR_BAD_SIZE;
    if (sf_proj_camera_unknowns(m) > SF_LM_MAX_CAMERA_UNKNOWNS) return SUBSFM_ERR_BAD_SIZE;
    return SUBSFM_OK;
}

/* B[len][len-1] (row-major): an orthonormal basis of the complement of v,
 * the columns other than k of the Householder reflector that maps v to the
 * axis k of its largest entry. */
static void tangent_basis(double *B, const double *v, int len)
{
    double h[12], hh = 0.0, l = sf_norm(v, len);
    int k = 0, r, c, col;
    for (r = 1; r < len; ++r)
        if (fabs(v[r]) > fabs(v[k])) k = r;
    for (r = 0; r < len; ++r) h[r] = v[r] / l;
    h[k] += h[k] >= 0.0 ? 1.0 : -1.0;
    for (r = 0; r < len; ++r) hh += h[r] * h[r];
    for (r = 0; r < len; ++r)
        for (c = 0, col = 0; c < len; ++c) {
            if (c == k) continue;
            B[r * (len - 1) + col] = (r == c ? 1.0 : 0.0) - 2.0 * h[r] * h[c] / hh;
            ++col;
        }
}

/* The basis of P_1: the 7 directions orthogonal to P_1 and to e e_k^T. */
static subsfm_status gauge_basis_p1(sf_proj_ctx *c, const double *P1)
{
    double e[3];
    int r, k;
    subsfm_status st;
    for (r = 0; r < 3; ++r) e[r] = P1[4 * r] * c->C0[0] + P1[4 * r + 1] * c->C0[1] +
                                   P1[4 * r + 2] * c->C0[2] + P1[4 * r + 3] * c->C0[3];
    for (k = 0; k < 12 * GAUGE_COLS; ++k) c->gauge[k] = 0.0;
    for (k = 0; k < 12; ++k) c->gauge[k] = P1[k];
    for (k = 0; k < 4; ++k)
        for (r = 0; r < 3; ++r) c->gauge[12 * (1 + k) + 4 * r + k] = e[r];
    st = sf_qr(12, GAUGE_COLS, c->gauge, 12, c->tau, c->work, c->lwork);
    if (st != SUBSFM_OK) return st;
    for (k = 0; k < 144; ++k) c->Q[k] = (k % 13 == 0) ? 1.0 : 0.0;
    st = sf_qr_apply('L', 'N', 12, 12, GAUGE_COLS, c->gauge, 12, c->tau, c->Q, 12, c->work, c->lwork);
    if (st != SUBSFM_OK) return st;
    for (r = 0; r < 12; ++r)
        for (k = 0; k < NNZ_P; ++k)
            c->BP[12 * NNZ_P + r * NNZ_P + k] = k < 12 - GAUGE_COLS ? c->Q[12 * (GAUGE_COLS + k) + r] : 0.0;
    return SUBSFM_OK;
}

static subsfm_status update_bases(sf_proj_ctx *c, const double *s)
{
    int i, j;
    for (i = 2; i < c->m; ++i) tangent_basis(c->BP + (size_t)i * 12 * NNZ_P, s + 12 * (size_t)i, 12);
    for (j = 0; j < c->n; ++j) tangent_basis(c->BX + 12 * (size_t)j, s + c->oX + 4 * (size_t)j, 4);
    return gauge_basis_p1(c, s + 12);
}

static void project(double y[3], const double *P, const double *X)
{
    int r;
    for (r = 0; r < 3; ++r) y[r] = P[4 * r] * X[0] + P[4 * r + 1] * X[1] + P[4 * r + 2] * X[2] + P[4 * r + 3] * X[3];
}

/* A projection this close to the line at infinity is not admissible. */
static int at_infinity(const double y[3], const double *P, const double *X)
{
    return !(fabs(y[2]) > 1e-14 * sf_norm(P, 12) * sf_norm(X, 4));
}

static int proj_residuals(void *ctx, const double *s, double *r)
{
    const sf_proj_ctx *c = (const sf_proj_ctx *)ctx;
    const sf_lm_obs *ob = c->obs;
    int j;
    for (j = 0; j < c->n; ++j) {
        const double *X = s + c->oX + 4 * (size_t)j;
        size_t k;
        for (k = ob->first[j]; k < ob->first[j + 1]; ++k) {
            const int i = ob->cam[k];
            const double *P = s + 12 * (size_t)i, *uk = c->u + 2 * ((size_t)i * c->n + j);
            double y[3];
            project(y, P, X);
            if (at_infinity(y, P, X)) return 1;
            r[2 * k] = y[0] / y[2] - uk[0];
            r[2 * k + 1] = y[1] / y[2] - uk[1];
        }
    }
    return 0;
}

/* Jc = (dr/dvec P_i) B_i (2 x 11) and Jp = (dr/dX_j) B_j (2 x 3) of one
 * observation. dr/dP_i[a][b] = D[:, a] X_b, so (dr/dvec P) B = D (X-weighted
 * rows of B): XB[a][q] = sum_b X_b B[4a + b][q]. */
static void observation_jacobian(double *Jc, double *Jp, const double *P, const double *B,
                                 const double *X, const double *BX, int moving)
{
    double y[3], D[6], PP[8], XB[3 * NNZ_P], iz;
    int a, b, q;
    project(y, P, X);
    iz = 1.0 / y[2];
    D[0] = iz; D[1] = 0.0; D[2] = -y[0] * iz * iz;
    D[3] = 0.0; D[4] = iz; D[5] = -y[1] * iz * iz;
    for (a = 0; a < 2; ++a)
        for (b = 0; b < 4; ++b) PP[4 * a + b] = D[3 * a] * P[b] + D[3 * a + 1] * P[4 + b] + D[3 * a + 2] * P[8 + b];
    for (a = 0; a < 2; ++a)
        for (q = 0; q < 3; ++q) {
            double v = 0.0;
            for (b = 0; b < 4; ++b) v += PP[4 * a + b] * BX[3 * b + q];
            Jp[3 * a + q] = v;
        }
    if (!moving) {
        for (q = 0; q < 2 * NNZ_SLOTS; ++q) Jc[q] = 0.0;
        return;
    }
    for (a = 0; a < 3; ++a)
        for (q = 0; q < NNZ_P; ++q) {
            const double *Bq = B + 4 * a * NNZ_P + q;
            XB[NNZ_P * a + q] = X[0] * Bq[0] + X[1] * Bq[NNZ_P] + X[2] * Bq[2 * NNZ_P] + X[3] * Bq[3 * NNZ_P];
        }
    for (q = 0; q < NNZ_P; ++q) {
        Jc[q] = D[0] * XB[q] + D[2] * XB[2 * NNZ_P + q];
        Jc[NNZ_SLOTS + q] = D[4] * XB[NNZ_P + q] + D[5] * XB[2 * NNZ_P + q];
    }
    Jc[NNZ_P] = Jc[NNZ_SLOTS + NNZ_P] = 0.0; /* the padding slot */
}

subsfm_status sf_proj_linearize(void *ctx, const double *s, double *Jc, double *Jp)
{
    sf_proj_ctx *c = (sf_proj_ctx *)ctx;
    const sf_lm_obs *ob = c->obs;
    subsfm_status st;
    int j;
    st = update_bases(c, s);
    if (st != SUBSFM_OK) return st;
    for (j = 0; j < c->n; ++j) {
        const double *X = s + c->oX + 4 * (size_t)j, *BX = c->BX + 12 * (size_t)j;
        size_t k;
        for (k = ob->first[j]; k < ob->first[j + 1]; ++k) {
            const int i = ob->cam[k];
            observation_jacobian(Jc + 2 * NNZ_SLOTS * k, Jp + 6 * k, s + 12 * (size_t)i,
                                 c->BP + (size_t)i * 12 * NNZ_P, X, BX, i > 0);
        }
    }
    return SUBSFM_OK;
}

/* v <- |v| (v + B d) / |v + B d|: a step on the sphere of v's norm. */
static double sphere_step(double *out, const double *v, const double *B, const double *d, int len,
                          int dim)
{
    double l = sf_norm(v, len), ln, dn = sf_norm(d, dim);
    int r, q;
    for (r = 0; r < len; ++r) {
        double t = v[r];
        for (q = 0; q < dim; ++q) t += B[r * dim + q] * d[q];
        out[r] = t;
    }
    ln = sf_norm(out, len);
    for (r = 0; r < len; ++r) out[r] *= l / ln;
    return dn / l;
}

double sf_proj_retract(void *ctx, double *out, const double *in, const double *dc, const double *dp)
{
    const sf_proj_ctx *c = (const sf_proj_ctx *)ctx;
    double size = 0.0, d[NNZ_P];
    int i, j, q;
    for (q = 0; q < 12; ++q) out[q] = in[q];
    for (i = 1; i < c->m; ++i) {
        const int *idx = c->cam_index + (size_t)i * NNZ_SLOTS;
        for (q = 0; q < NNZ_P; ++q) d[q] = idx[q] < 0 ? 0.0 : dc[idx[q]];
        size = fmax(size, sphere_step(out + 12 * (size_t)i, in + 12 * (size_t)i,
                                      c->BP + (size_t)i * 12 * NNZ_P, d, 12, NNZ_P));
    }
    for (j = 0; j < c->n; ++j)
        size = fmax(size, sphere_step(out + c->oX + 4 * (size_t)j, in + c->oX + 4 * (size_t)j,
                                      c->BX + 12 * (size_t)j, dp + 3 * (size_t)j, 4, 3));
    return size;
}

static double det3_cols(const double *P, int c0, int c1, int c2)
{
    return P[c0] * (P[4 + c1] * P[8 + c2] - P[4 + c2] * P[8 + c1]) -
           P[c1] * (P[4 + c0] * P[8 + c2] - P[4 + c2] * P[8 + c0]) +
           P[c2] * (P[4 + c0] * P[8 + c1] - P[4 + c1] * P[8 + c0]);
}

/* The exponent e of 2^e with max |v_k| 2^-e in [0.5, 1) (no overflow of a norm). */
static int magnitude_exponent(const double *v, int len)
{
    double big = 0.0;
    int k, e;
    for (k = 0; k < len; ++k) big = fmax(big, fabs(v[k]));
    frexp(big, &e);
    return e;
}

/* Each P_i and X_j divided by the power of two 2^e with max |v_k| 2^-e in [0.5, 1):
 * the projections change by exact powers of two, the residuals not at all,
 * and the Jacobian's columns no longer depend on the caller's units (P in
 * units 1e12 times larger than X would put the camera columns 1e24 below
 * the point columns, under the floor of Marquardt's scaling). */
static void normalise_norms(sf_proj_ctx *c, double *s)
{
    int i, j, q;
    for (i = 0; i < c->m; ++i) {
        c->expP[i] = magnitude_exponent(s + 12 * (size_t)i, 12);
        for (q = 0; q < 12; ++q) s[12 * (size_t)i + q] = ldexp(s[12 * (size_t)i + q], -c->expP[i]);
    }
    for (j = 0; j < c->n; ++j) {
        double *Xj = s + c->oX + 4 * (size_t)j;
        c->expX[j] = magnitude_exponent(Xj, 4);
        for (q = 0; q < 4; ++q) Xj[q] = ldexp(Xj[q], -c->expX[j]);
    }
}

subsfm_status sf_proj_setup(sf_proj_ctx *c, sf_lm_problem *pb, sf_proj_slices *sl, sf_lm_work *w,
                            const double *u, const unsigned char *visible, const double *P,
                            const double *X, int m, int n)
{
    double *s = w->state_a, e[3], p0n, p1n;
    int i, j, q, next = 0;
    c->m = m;
    c->n = n;
    c->u = u;
    sf_lm_obs_build(&sl->obs, visible, m, n);
    c->obs = &sl->obs;
    c->cam_index = sl->cam_index;
    c->expP = sl->expP;
    c->expX = sl->expX;
    c->BP = sl->BP;
    c->BX = sl->BX;
    c->gauge = sl->gauge;
    c->Q = sl->Q;
    c->tau = sl->tau;
    c->work = sl->work;
    c->lwork = sl->lwork;
    c->oX = 12 * (size_t)m;
    for (i = 0; i < 12 * m; ++i) s[i] = P[i];
    for (j = 0; j < n; ++j)
        for (q = 0; q < 4; ++q) s[c->oX + 4 * (size_t)j + q] = X[(size_t)q * n + j];
    for (i = 0; i < m; ++i)
        if (!(sf_norm(s + 12 * (size_t)i, 12) > 0.0)) return SUBSFM_ERR_DEGENERATE;
    for (j = 0; j < n; ++j)
        if (!(sf_norm(s + c->oX + 4 * (size_t)j, 4) > 0.0)) return SUBSFM_ERR_DEGENERATE;
    normalise_norms(c, s);
    P = s; /* the checks below are scale-free; read the normalised cameras */
    /* C_0: the signed 3x3 minors of P_0 (P_0 C_0 = 0) */
    c->C0[0] = det3_cols(P, 1, 2, 3);
    c->C0[1] = -det3_cols(P, 0, 2, 3);
    c->C0[2] = det3_cols(P, 0, 1, 3);
    c->C0[3] = -det3_cols(P, 0, 1, 2);
    p0n = sf_norm(P, 12);
    p1n = sf_norm(P + 12, 12);
    if (!(sf_norm(c->C0, 4) > 1e-12 * p0n * p0n * p0n)) return SUBSFM_ERR_DEGENERATE;
    project(e, P + 12, c->C0);
    if (!(sf_norm3(e) > 1e-10 * p1n * sf_norm(c->C0, 4))) return SUBSFM_ERR_DEGENERATE;
    for (q = 0; q < NNZ_SLOTS; ++q) c->cam_index[q] = -1;
    for (i = 1; i < m; ++i)
        for (q = 0; q < NNZ_SLOTS; ++q)
            c->cam_index[(size_t)i * NNZ_SLOTS + q] =
                (q == NNZ_P || (i == 1 && q >= 12 - GAUGE_COLS)) ? -1 : next++;
    pb->nf = m;
    pb->np = n;
    pb->nc = (int)sf_proj_camera_unknowns(m);
    pb->nnz = NNZ_SLOTS;
    pb->cam_index = c->cam_index;
    pb->obs = c->obs;
    pb->state_len = c->oX + 4 * (size_t)n;
    pb->ctx = c;
    pb->residuals = proj_residuals;
    pb->linearize = sf_proj_linearize;
    pb->retract = sf_proj_retract;
    pb->chord_steps = 0; /* the tangent bases move with each linearisation */
    pb->statistical_stop = 0; /* the projective refinement stops at its tolerances */
    if (proj_residuals(c, s, w->r) != 0) return SUBSFM_ERR_POINT_AT_INFINITY;
    return SUBSFM_OK;
}

subsfm_status sf_proj_bind_workspace(sf_proj_slices *sl, sf_lm_work *w, int m, int n, size_t n_obs,
                                     void *ws, size_t ws_size)
{
    sf_arena a;
    subsfm_status st;
    sf_arena_measure(&a);
    sf_proj_layout(&a, m, n, n_obs, sl, w);
    st = sf_workspace_check(ws, ws_size, sf_arena_total(&a));
    if (st != SUBSFM_OK) return st;
    sf_arena_init(&a, ws, ws_size);
    sf_proj_layout(&a, m, n, n_obs, sl, w);
    return a.exhausted || a.overflow ? SUBSFM_ERR_INTERNAL : SUBSFM_OK;
}


/* The residuals (2) at state s, called directly (not through sf_lm_problem's
 * pointer) by the tests' probe, so that make check-stack sees no cycle. */
int sf_proj_residuals(const sf_proj_ctx *c, const double *s, double *r)
{
    return proj_residuals((void *)c, s, r);
}
