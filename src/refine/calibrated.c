/* calibrated.c - re-projection error minimisation for calibrated cameras
 * (paper 000, section 4, item 2: the "optimal" algorithm), general or planar
 * motion. Parameterisation and gauge: include/subsfm.h, refine section.
 *
 * Observation (i, p): Y = R^i (X_p - T^i), r = pi(Y) - x_p^i with
 * pi(Y) = (Y_1, Y_2) / Y_3, so with P = d pi / dY = [1/Y3 0 -Y1/Y3^2; 0 1/Y3 -Y2/Y3^2]:
 *   rotation R <- exp([w]_x) R:     dr/dw = -P [Y]_x
 *   centre T:                       dr/dT = -P R
 *   point X:                        dr/dX =  P R
 *   planar T = Q (a_1, a_2, 0)^T, Q <- Q exp([(d_1, d_2, 0)]_x):
 *                                   dr/da_k = -P R q_k (q_k column k of Q)
 *                                   dr/dd = P R Q [e]_x (first two columns), e = (a_1, a_2, 0)
 */
#include "refine.h"
#include "core/linalg.h"
#include <math.h>

/* Camera unknowns per observation: w (3) and T (3), or w (3), a (2) and the normal (2). */
#define NNZ_GENERAL 6
#define NNZ_PLANAR 8 /* the 7, padded to an even count (lm_schur.c) */

typedef struct calib_ctx {
    int nf, np, planar, nnz;
    const double *x;  /* observations x[nf][np][2], the caller's */
    const sf_lm_obs *obs; /* the observations made, point by point */
    int *cam_index;   /* [nf][nnz] */
    double *RQ, *RQE; /* [nf][9] each, planar: R^i Q and R^i Q [e^i]_x at the last linearisation */
    /* offsets of the blocks in a state */
    size_t oR, oT, oX, oQ, oA;
    int scale_exp;    /* the state's T and X are the caller's times 2^-scale_exp */
} calib_ctx;

typedef struct calib_slices {
    int *cam_index;
    int *order;       /* [np] scratch of the distinct-track count */
    double *RQ, *RQE; /* [nf][9] each */
    sf_lm_obs obs;
    double *eig_work;
    size_t eig_lwork;
} calib_slices;

static int nnz_of(int planar) { return planar ? NNZ_PLANAR : NNZ_GENERAL; }

/* Camera unknowns: 6 per moving frame, or 5 plus the normal's 2, less the scale. */
static long camera_unknowns(int nf, int planar)
{
    return planar ? 5L * (nf - 1) + 2 - 1 : 6L * (nf - 1) - 1;
}

static size_t state_length(int nf, int np, int *ov)
{
    /* R[nf][9], T[nf][3], X[np][3], Q[9], a[nf][2] */
    size_t n = sf_size_mul(14, (size_t)nf, ov);
    n = sf_size_add(n, sf_size_mul(3, (size_t)np, ov), ov);
    return sf_size_add(n, 9, ov);
}

static void calibrated_layout(sf_arena *a, int nf, int np, int planar, calib_slices *s,
                              sf_lm_work *w)
{
    int ov = 0;
    size_t state_len = state_length(nf, np, &ov);
    size_t lw = 0;
    if (ov) a->overflow = 1;
    if (sf_sym_eig_lwork('V', 3, &lw) != SUBSFM_OK) a->overflow = 1;
    s->eig_lwork = lw;
    s->cam_index = sf_arena_ints(a, sf_size_mul((size_t)nf, (size_t)nnz_of(planar), &a->overflow));
    s->order = sf_arena_ints(a, (size_t)np);
    s->eig_work = sf_arena_doubles(a, lw + 9 + 3);
    s->RQ = sf_arena_doubles(a, sf_size_mul(9, (size_t)nf, &a->overflow));
    s->RQE = sf_arena_doubles(a, sf_size_mul(9, (size_t)nf, &a->overflow));
    /* the dense count: a mask only shortens the lists (the header's one workspace) */
    sf_lm_obs_layout(a, np, sf_size_mul((size_t)nf, (size_t)np, &a->overflow), &s->obs);
    sf_lm_layout(a, nf, np, s->obs.n_obs, (int)camera_unknowns(nf, planar), nnz_of(planar),
                 state_len, w);
}

static subsfm_status check_sizes(int nf, int np, int planar)
{
    long unknowns;
    if (nf < 2 || np < 1) return SUBSFM_ERR_BAD_SIZE;
    /* counts that make the index arithmetic overflow int are out of range
     * too: a limit of the API, not a byte count beyond size_t */
    if (nf > 1000000 || np > 100000000 || (double)nf * np * 2.0 > 2e9) return SUBSFM_ERR_BAD_SIZE;
    unknowns = camera_unknowns(nf, planar) + 3L * np;
    if (2L * nf * np < unknowns) return SUBSFM_ERR_BAD_SIZE;
    if (camera_unknowns(nf, planar) > SF_LM_MAX_CAMERA_UNKNOWNS) return SUBSFM_ERR_BAD_SIZE;
    return SUBSFM_OK;
}

/* The robust loss in normalised units: c = loss_scale_px / focal_px. */
static subsfm_status calibrated_loss(sf_lm_loss *loss, const subsfm_refine_options *o)
{
    return sf_lm_loss_init(loss, o->loss, o->loss_scale_px / o->focal_px);
}

subsfm_status subsfm_refine_workspace_size(size_t *size, int nf, int np,
                                           const subsfm_refine_options *opts)
{
    subsfm_refine_options o;
    subsfm_status st;
    sf_arena a;
    calib_slices s;
    sf_lm_work w;
    sf_lm_loss loss;
    if (size == NULL) return SUBSFM_ERR_NULL_POINTER;
    st = sf_refine_read_options(&o, opts);
    if (st != SUBSFM_OK) return st;
    st = calibrated_loss(&loss, &o);
    if (st != SUBSFM_OK) return st;
    st = check_sizes(nf, np, o.planar);
    if (st != SUBSFM_OK) return st;
    sf_arena_measure(&a);
    calibrated_layout(&a, nf, np, o.planar, &s, &w);
    if (a.overflow) return SUBSFM_ERR_SIZE_OVERFLOW;
    *size = sf_arena_total(&a);
    return SUBSFM_OK;
}

/* ---- the problem's callbacks ---------------------------------------------- */

/* Y = R^i (X_p - T^i) for the state s. */
static void camera_point(double Y[3], const calib_ctx *c, const double *s, int i, int p)
{
    const double *R = s + c->oR + 9 * (size_t)i, *T = s + c->oT + 3 * (size_t)i;
    const double *X = s + c->oX + 3 * (size_t)p;
    double d[3];
    d[0] = X[0] - T[0];
    d[1] = X[1] - T[1];
    d[2] = X[2] - T[2];
    Y[0] = R[0] * d[0] + R[1] * d[1] + R[2] * d[2];
    Y[1] = R[3] * d[0] + R[4] * d[1] + R[5] * d[2];
    Y[2] = R[6] * d[0] + R[7] * d[1] + R[8] * d[2];
}

static int calib_residuals(void *ctx, const double *s, double *r)
{
    const calib_ctx *c = (const calib_ctx *)ctx;
    const sf_lm_obs *ob = c->obs;
    int p;
    for (p = 0; p < c->np; ++p) {
        size_t k;
        for (k = ob->first[p]; k < ob->first[p + 1]; ++k) {
            const double *xk = c->x + 2 * ((size_t)ob->cam[k] * c->np + p);
            double Y[3];
            camera_point(Y, c, s, ob->cam[k], p);
            if (!(Y[2] > 0.0)) return 1; /* behind a camera that sees it: not admissible */
            r[2 * k] = Y[0] / Y[2] - xk[0];
            r[2 * k + 1] = Y[1] / Y[2] - xk[1];
        }
    }
    return 0;
}

static void skew(double K[9], const double v[3])
{
    K[0] = 0.0;   K[1] = -v[2]; K[2] = v[1];
    K[3] = v[2];  K[4] = 0.0;   K[5] = -v[0];
    K[6] = -v[1]; K[7] = v[0];  K[8] = 0.0;
}

/* Planar: R^i Q and R^i Q [e^i]_x (e^i = (a^i_1, a^i_2, 0)) of every frame. */
static void planar_products(calib_ctx *c, const double *s)
{
    const double *Q = s + c->oQ;
    int i;
    for (i = 0; i < c->nf; ++i) {
        const double *ai = s + c->oA + 2 * (size_t)i;
        double E[9], e[3];
        e[0] = ai[0];
        e[1] = ai[1];
        e[2] = 0.0;
        skew(E, e);
        sf_mat3_mul(c->RQ + 9 * (size_t)i, s + c->oR + 9 * (size_t)i, Q);
        sf_mat3_mul(c->RQE + 9 * (size_t)i, c->RQ + 9 * (size_t)i, E);
    }
}

/* out[2][3] = P M for P = d pi / dY at Y, with (xn, yn) = pi(Y) and iz = 1 / Y_3:
 * the rows iz (M_1 - xn M_3) and iz (M_2 - yn M_3). */
static void projection_times(double out[6], const double M[9], double xn, double yn, double iz)
{
    int b;
    for (b = 0; b < 3; ++b) {
        out[b] = iz * (M[b] - xn * M[6 + b]);
        out[3 + b] = iz * (M[3 + b] - yn * M[6 + b]);
    }
}

/* Jc (2 x nnz) and Jp (2 x 3) of observation (i, p) at Y = R^i (X_p - T^i)
 * (the derivatives at the top of the file; -P [Y]_x in closed form). */
static void observation_jacobian(double *Jc, double *Jp, const calib_ctx *c, const double *s,
                                 int i, const double Y[3])
{
    const int nnz = c->nnz;
    const double iz = 1.0 / Y[2], xn = Y[0] * iz, yn = Y[1] * iz;
    int a, b;
    projection_times(Jp, s + c->oR + 9 * (size_t)i, xn, yn, iz); /* P R */
    if (i == 0 || c->planar) /* frame 0 is fixed; the planar padding slot stays 0 */
        for (a = 0; a < 2 * nnz; ++a) Jc[a] = 0.0;
    if (i == 0) return;
    /* dr/dw = -P [Y]_x */
    Jc[0] = -xn * yn;
    Jc[1] = 1.0 + xn * xn;
    Jc[2] = -yn;
    Jc[nnz] = -(1.0 + yn * yn);
    Jc[nnz + 1] = xn * yn;
    Jc[nnz + 2] = xn;
    if (!c->planar) {
        for (a = 0; a < 2; ++a)
            for (b = 0; b < 3; ++b) Jc[a * nnz + 3 + b] = -Jp[3 * a + b];
    } else {
        double PRQ[6], PRQE[6];
        projection_times(PRQ, c->RQ + 9 * (size_t)i, xn, yn, iz);
        projection_times(PRQE, c->RQE + 9 * (size_t)i, xn, yn, iz);
        for (a = 0; a < 2; ++a) {
            Jc[a * nnz + 3] = -PRQ[3 * a];
            Jc[a * nnz + 4] = -PRQ[3 * a + 1];
            Jc[a * nnz + 5] = PRQE[3 * a];
            Jc[a * nnz + 6] = PRQE[3 * a + 1];
        }
    }
}

static subsfm_status calib_linearize(void *ctx, const double *s, double *Jc, double *Jp)
{
    calib_ctx *c = (calib_ctx *)ctx;
    const sf_lm_obs *ob = c->obs;
    int p;
    if (c->planar) planar_products(c, s);
    for (p = 0; p < c->np; ++p) {
        size_t k;
        for (k = ob->first[p]; k < ob->first[p + 1]; ++k) {
            double Y[3];
            camera_point(Y, c, s, ob->cam[k], p);
            observation_jacobian(Jc + 2 * (size_t)c->nnz * k, Jp + 6 * k, c, s, ob->cam[k], Y);
        }
    }
    return SUBSFM_OK;
}

/* T^i = Q (a^i_1, a^i_2, 0) for every frame. */
static void planar_translations(const calib_ctx *c, double *s)
{
    const double *Q = s + c->oQ;
    int i, b;
    for (i = 0; i < c->nf; ++i) {
        const double *ai = s + c->oA + 2 * (size_t)i;
        double *T = s + c->oT + 3 * (size_t)i;
        for (b = 0; b < 3; ++b) T[b] = Q[3 * b] * ai[0] + Q[3 * b + 1] * ai[1];
    }
}

static double calib_retract(void *ctx, double *out, const double *in, const double *dc,
                            const double *dp)
{
    const calib_ctx *c = (const calib_ctx *)ctx;
    const int nnz = c->nnz;
    size_t n = c->oA + 2 * (size_t)c->nf, j;
    double size = 0.0, tscale = 0.0, delta[SF_LM_MAX_CAM_NNZ];
    int i, p, a;
    for (j = 0; j < n; ++j) out[j] = in[j];
    for (i = 1; i < c->nf; ++i) tscale = fmax(tscale, sf_norm3(in + c->oT + 3 * (size_t)i));
    for (i = 1; i < c->nf; ++i) {
        const int *idx = c->cam_index + (size_t)i * nnz;
        double Rw[9], *R = out + c->oR + 9 * (size_t)i;
        for (a = 0; a < nnz; ++a) delta[a] = idx[a] < 0 ? 0.0 : dc[idx[a]];
        sf_rotation_exp(Rw, delta);
        sf_mat3_mul(R, Rw, R);
        size = fmax(size, sf_norm3(delta));
        if (!c->planar) {
            double *T = out + c->oT + 3 * (size_t)i;
            for (a = 0; a < 3; ++a) T[a] += delta[3 + a];
            size = fmax(size, sf_norm3(delta + 3) / tscale);
        } else {
            double *ai = out + c->oA + 2 * (size_t)i;
            ai[0] += delta[3];
            ai[1] += delta[4];
            size = fmax(size, hypot(delta[3], delta[4]) / tscale);
        }
    }
    if (c->planar) {
        /* the normal's unknowns are shared: read them from any moving frame */
        const int *idx = c->cam_index + (size_t)nnz;
        double d[3], E[9], *Q = out + c->oQ;
        d[0] = idx[5] < 0 ? 0.0 : dc[idx[5]];
        d[1] = idx[6] < 0 ? 0.0 : dc[idx[6]];
        d[2] = 0.0;
        sf_rotation_exp(E, d);
        sf_mat3_mul(Q, Q, E);
        size = fmax(size, hypot(d[0], d[1]));
        planar_translations(c, out);
    }
    for (p = 0; p < c->np; ++p) {
        double *X = out + c->oX + 3 * (size_t)p;
        double xn = sf_norm3(X);
        for (a = 0; a < 3; ++a) X[a] += dp[3 * p + a];
        size = fmax(size, sf_norm3(dp + 3 * p) / xn);
    }
    return size;
}

/* ---- set-up shared by the solver and the probe ----------------------------- */

static subsfm_status check_inputs(const double *x, const unsigned char *visible, const double *R,
                                  const double *T, const double *Z, const double *X,
                                  const double *normal, int nf, int np)
{
    if (!sf_refine_observations_usable(x, visible, nf, np) ||
        !sf_all_finite(R + 9, 9 * (size_t)(nf - 1)) ||
        !sf_all_finite(T + 3, 3 * (size_t)(nf - 1)) ||
        (X != NULL ? !sf_all_finite(X, 3 * (size_t)np) : !sf_all_finite(Z, (size_t)np)) ||
        (normal != NULL && !sf_all_finite(normal, 3)))
        return SUBSFM_ERR_NONFINITE;
    return SUBSFM_OK;
}

/* The unit normal of least spread of the centres T^1..T^{nf-1}. */
static subsfm_status least_spread_direction(double n[3], const double *T, int nf,
                                            const calib_slices *sl)
{
    double *M = sl->eig_work + sl->eig_lwork, *wv = M + 9;
    int i, a, b;
    subsfm_status st;
    for (a = 0; a < 9; ++a) M[a] = 0.0;
    for (i = 1; i < nf; ++i)
        for (a = 0; a < 3; ++a)
            for (b = 0; b < 3; ++b) M[3 * b + a] += T[3 * i + a] * T[3 * i + b];
    st = sf_sym_eig('V', 3, M, 3, wv, sl->eig_work, sl->eig_lwork);
    if (st != SUBSFM_OK) return st;
    for (a = 0; a < 3; ++a) n[a] = M[a]; /* column 0: the smallest eigenvalue */
    return SUBSFM_OK;
}

/* Q = [u_1 u_2 n], a right-handed orthonormal frame around the unit n. */
static void frame_around_normal(double Q[9], const double n[3])
{
    double e[3] = { 0.0, 0.0, 0.0 }, u1[3], u2[3], l;
    int k = 0, a;
    if (fabs(n[1]) < fabs(n[k])) k = 1;
    if (fabs(n[2]) < fabs(n[k])) k = 2;
    e[k] = 1.0;
    sf_cross3(u1, n, e);
    l = sf_norm3(u1);
    for (a = 0; a < 3; ++a) u1[a] /= l;
    sf_cross3(u2, n, u1);
    for (a = 0; a < 3; ++a) {
        Q[3 * a] = u1[a];
        Q[3 * a + 1] = u2[a];
        Q[3 * a + 2] = n[a];
    }
}

/* Units of the start: T, X (and a) divided by the power of two 2^e nearest
 * above the gauge coordinate's magnitude, so that the problem is solved in
 * units where that coordinate lies in [0.5, 1). The residuals do not change
 * (bit for bit: a power of two scales exactly), but the columns of the
 * Jacobian no longer depend on the caller's units: a start in units 1e12
 * times larger would otherwise put the translation and point columns 1e24
 * below the rotation columns, under the floor of Marquardt's scaling. */
static void normalise_scale(calib_ctx *c, double *s, double big)
{
    frexp(big, &c->scale_exp);
    sf_refine_scale_pow2(s + c->oT, s + c->oT, c->oQ - c->oT, -c->scale_exp); /* T and X */
    sf_refine_scale_pow2(s + c->oA, s + c->oA, 2 * (size_t)c->nf, -c->scale_exp);
}

/* Fills ctx, the problem and the start state in w->state_a; indexes the camera
 * unknowns with the scale gauge of the header. */
static subsfm_status calibrated_setup(calib_ctx *c, sf_lm_problem *pb, calib_slices *sl,
                                      sf_lm_work *w, const double *x,
                                      const unsigned char *visible, const double *R,
                                      const double *T, const double *Z, const double *X,
                                      const double *normal, int nf, int np, int planar)
{
    double *s = w->state_a, big = 0.0;
    int i, p, a, fixed_frame = -1, fixed_slot = -1, next = 0, nslot;
    subsfm_status st;
    c->nf = nf;
    c->np = np;
    c->planar = planar;
    c->nnz = nnz_of(planar);
    c->x = x;
    c->cam_index = sl->cam_index;
    c->RQ = sl->RQ;
    c->RQE = sl->RQE;
    sf_lm_obs_build(&sl->obs, visible, nf, np);
    c->obs = &sl->obs;
    c->oR = 0;
    c->oT = 9 * (size_t)nf;
    c->oX = 12 * (size_t)nf;
    c->oQ = c->oX + 3 * (size_t)np;
    c->oA = c->oQ + 9;
    /* start state: R^0 = I, T^0 = 0, each R^i the rotation nearest to the input */
    sf_mat3_identity(s + c->oR);
    for (a = 0; a < 3; ++a) s[c->oT + a] = 0.0;
    for (i = 1; i < nf; ++i) {
        st = sf_nearest_rotation(s + c->oR + 9 * (size_t)i, R + 9 * (size_t)i);
        if (st != SUBSFM_OK) return st;
        for (a = 0; a < 3; ++a) s[c->oT + 3 * (size_t)i + a] = T[3 * i + a];
    }
    for (p = 0; p < np; ++p)
        for (a = 0; a < 3; ++a)
            s[c->oX + 3 * (size_t)p + a] =
                X != NULL ? X[3 * p + a] : Z[p] * (a < 2 ? x[2 * p + a] : 1.0);
    sf_mat3_identity(s + c->oQ);
    for (i = 0; i < 2 * nf; ++i) s[c->oA + i] = 0.0;
    if (planar) {
        double n[3], l;
        if (normal != NULL) {
            for (a = 0; a < 3; ++a) n[a] = normal[a];
        } else {
            st = least_spread_direction(n, s + c->oT, nf, sl);
            if (st != SUBSFM_OK) return st;
        }
        l = sf_norm3(n);
        if (!(l > 0.0)) return SUBSFM_ERR_DEGENERATE;
        for (a = 0; a < 3; ++a) n[a] /= l;
        frame_around_normal(s + c->oQ, n);
        for (i = 1; i < nf; ++i) {
            const double *Ti = s + c->oT + 3 * (size_t)i;
            const double *Q = s + c->oQ;
            s[c->oA + 2 * (size_t)i] = Q[0] * Ti[0] + Q[3] * Ti[1] + Q[6] * Ti[2];
            s[c->oA + 2 * (size_t)i + 1] = Q[1] * Ti[0] + Q[4] * Ti[1] + Q[7] * Ti[2];
        }
        planar_translations(c, s);
    }
    /* scale gauge: the start coordinate of largest magnitude stays fixed */
    nslot = planar ? 2 : 3;
    for (i = 1; i < nf; ++i)
        for (a = 0; a < nslot; ++a) {
            double v = fabs(planar ? s[c->oA + 2 * (size_t)i + a] : s[c->oT + 3 * (size_t)i + a]);
            if (v > big) { big = v; fixed_frame = i; fixed_slot = 3 + a; }
        }
    if (!(big > 0.0)) return SUBSFM_ERR_DEGENERATE;
    normalise_scale(c, s, big);
    for (a = 0; a < nf * c->nnz; ++a) c->cam_index[a] = -1;
    for (i = 1; i < nf; ++i)
        for (a = 0; a < 3 + nslot; ++a)
            c->cam_index[(size_t)i * c->nnz + a] = (i == fixed_frame && a == fixed_slot) ? -1 : next++;
    if (planar)
        for (i = 1; i < nf; ++i) {
            c->cam_index[(size_t)i * c->nnz + 5] = next;
            c->cam_index[(size_t)i * c->nnz + 6] = next + 1;
        }
    pb->nf = nf;
    pb->np = np;
    pb->nc = (int)camera_unknowns(nf, planar);
    pb->nnz = c->nnz;
    pb->cam_index = c->cam_index;
    pb->obs = c->obs;
    pb->state_len = c->oA + 2 * (size_t)nf;
    pb->ctx = c;
    pb->residuals = calib_residuals;
    pb->linearize = calib_linearize;
    pb->retract = calib_retract;
    pb->chord_steps = 1; /* rotations by left factors, T, X, a additive, Q by right factors */
    pb->statistical_stop = 1;
    /* every start point in front of every camera that observes it: sf_lm_run's
     * first residuals (SUBSFM_ERR_POINT_AT_INFINITY) */
    return SUBSFM_OK;
}

static subsfm_status bind_workspace(calib_slices *sl, sf_lm_work *w, int nf, int np, int planar,
                                    void *workspace, size_t workspace_size)
{
    sf_arena a;
    size_t needed;
    subsfm_status st;
    sf_arena_measure(&a);
    calibrated_layout(&a, nf, np, planar, sl, w);
    needed = sf_arena_total(&a);
    st = sf_workspace_check(workspace, workspace_size, needed);
    if (st != SUBSFM_OK) return st;
    sf_arena_init(&a, workspace, workspace_size);
    calibrated_layout(&a, nf, np, planar, sl, w);
    return a.exhausted || a.overflow ? SUBSFM_ERR_INTERNAL : SUBSFM_OK;
}

subsfm_status subsfm_refine_solve(double *R_out, double *T_out, double *Z_out, double *X_out,
                                  double *normal_out, subsfm_refine_report *report,
                                  double *cost_history, const double *x, const double *R,
                                  const double *T, const double *Z, const double *X,
                                  const double *normal, int nf, int np,
                                  const subsfm_refine_options *opts, void *workspace,
                                  size_t workspace_size)
{
    /* the dense problem is the all-observed case */
    return subsfm_refine_solve_visible(R_out, T_out, Z_out, X_out, normal_out, report,
                                       cost_history, x, NULL, R, T, Z, X, normal, nf, np, opts,
                                       workspace, workspace_size);
}

subsfm_status subsfm_refine_solve_visible(double *R_out, double *T_out, double *Z_out,
                                          double *X_out, double *normal_out,
                                          subsfm_refine_report *report, double *cost_history,
                                          const double *x, const unsigned char *visible,
                                          const double *R, const double *T, const double *Z,
                                          const double *X, const double *normal, int nf, int np,
                                          const subsfm_refine_options *opts, void *workspace,
                                          size_t workspace_size)
{
    return sf_refine_solve_calibrated(R_out, T_out, Z_out, X_out, normal_out, report, cost_history,
                                      x, visible, R, T, Z, X, normal, nf, np, opts, workspace,
                                      workspace_size, 1);
}

subsfm_status sf_refine_solve_calibrated(double *R_out, double *T_out, double *Z_out, double *X_out,
                                         double *normal_out, subsfm_refine_report *report,
                                         double *cost_history, const double *x,
                                         const unsigned char *visible, const double *R,
                                         const double *T, const double *Z, const double *X,
                                         const double *normal, int nf, int np,
                                         const subsfm_refine_options *opts, void *workspace,
                                         size_t workspace_size, int chord_steps)
{
    subsfm_refine_options o;
    subsfm_status st, run;
    calib_slices sl;
    sf_lm_work w;
    calib_ctx c;
    sf_lm_problem pb;
    sf_lm_loss loss;
    sf_lm_result res;
    const double *s;
    int i, p, a;
    if (R_out == NULL || T_out == NULL || Z_out == NULL || x == NULL || R == NULL || T == NULL ||
        (Z == NULL && X == NULL) || workspace == NULL)
        return SUBSFM_ERR_NULL_POINTER;
    st = sf_refine_read_options(&o, opts);
    if (st != SUBSFM_OK) return st;
    st = calibrated_loss(&loss, &o);
    if (st != SUBSFM_OK) return st;
    st = sf_refine_check_report(report);
    if (st != SUBSFM_OK) return st;
    st = check_sizes(nf, np, o.planar);
    if (st != SUBSFM_OK) return st;
    st = bind_workspace(&sl, &w, nf, np, o.planar, workspace, workspace_size);
    if (st != SUBSFM_OK) return st;
    st = sf_refine_check_calibrated_mask(visible, nf, np, camera_unknowns(nf, o.planar));
    if (st != SUBSFM_OK) return st;
    st = check_inputs(x, visible, R, T, Z, X, normal, nf, np);
    if (st != SUBSFM_OK) return st;
    st = sf_refine_check_distinct_tracks(sl.order, x, visible, nf, np, camera_unknowns(nf, o.planar));
    if (st != SUBSFM_OK) return st;
    st = calibrated_setup(&c, &pb, &sl, &w, x, visible, R, T, Z, X, normal, nf, np, o.planar);
    if (st != SUBSFM_OK) return st;
    pb.chord_steps = chord_steps;
    run = sf_lm_run(&res, cost_history, &pb, &loss, &o, &w);
    if (run < 0) return run;
    s = res.state;
    /* T and X in the caller's units: a start near DBL_MAX may end beyond it */
    if (!sf_refine_fits_scaled(s + c.oT, c.oQ - c.oT, c.scale_exp)) return SUBSFM_ERR_NONFINITE;
    for (i = 0; i < 9 * nf; ++i) R_out[i] = s[c.oR + i];
    sf_refine_scale_pow2(T_out, s + c.oT, 3 * (size_t)nf, c.scale_exp);
    if (X_out != NULL) sf_refine_scale_pow2(X_out, s + c.oX, 3 * (size_t)np, c.scale_exp);
    for (p = 0; p < np; ++p)
        sf_refine_scale_pow2(Z_out + p, s + c.oX + 3 * (size_t)p + 2, 1, c.scale_exp);
    if (normal_out != NULL) {
        for (a = 0; a < 3; ++a) normal_out[a] = o.planar ? s[c.oQ + 3 * a + 2] : 0.0;
    }
    sf_refine_write_report(report, &res);
    return run;
}

/* ---- probe for the tests (refine.h) ------------------------------------------ */

subsfm_status sf_refine_calibrated_probe(double *r, double *J, int *n_unknowns, const double *delta,
                                         const double *x, const double *R, const double *T,
                                         const double *X, const double *normal, int nf, int np,
                                         int planar, void *ws, size_t ws_size)
{
    calib_slices sl;
    sf_lm_work w;
    calib_ctx c;
    sf_lm_problem pb;
    subsfm_status st;
    int i, p, a, b, nu;
    if (n_unknowns == NULL || x == NULL || R == NULL || T == NULL || X == NULL) return SUBSFM_ERR_NULL_POINTER;
    st = check_sizes(nf, np, planar);
    if (st != SUBSFM_OK) return st;
    nu = (int)camera_unknowns(nf, planar) + 3 * np;
    *n_unknowns = nu;
    if (r == NULL) return SUBSFM_OK;
    st = bind_workspace(&sl, &w, nf, np, planar, ws, ws_size);
    if (st != SUBSFM_OK) return st;
    st = calibrated_setup(&c, &pb, &sl, &w, x, NULL, R, T, NULL, X, normal, nf, np, planar);
    if (st != SUBSFM_OK) return st;
    if (delta != NULL) {
        size_t j;
        calib_retract(&c, w.state_b, w.state_a, delta, delta + pb.nc);
        for (j = 0; j < pb.state_len; ++j) w.state_a[j] = w.state_b[j];
    }
    if (calib_residuals(&c, w.state_a, w.r) != 0) return SUBSFM_ERR_POINT_AT_INFINITY;
    if (J != NULL) {
        st = calib_linearize(&c, w.state_a, w.Jc, w.Jp);
        if (st != SUBSFM_OK) return st;
        for (i = 0; i < 2 * nf * np * nu; ++i) J[i] = 0.0;
    }
    /* from the engine's order (point by point) to the dense rows (frame by frame) */
    for (p = 0; p < np; ++p) {
        size_t k;
        for (k = sl.obs.first[p]; k < sl.obs.first[p + 1]; ++k) {
            size_t d = (size_t)sl.obs.cam[k] * np + p;
            const int *idx = c.cam_index + (size_t)sl.obs.cam[k] * c.nnz;
            for (a = 0; a < 2; ++a) {
                double *row;
                r[2 * d + a] = w.r[2 * k + a];
                if (J == NULL) continue;
                row = J + (2 * d + a) * (size_t)nu;
                for (b = 0; b < c.nnz; ++b)
                    if (idx[b] >= 0) row[idx[b]] += w.Jc[k * 2 * c.nnz + (size_t)a * c.nnz + b];
                for (b = 0; b < 3; ++b) row[pb.nc + 3 * p + b] = w.Jp[6 * k + 3 * a + b];
            }
        }
    }
    return SUBSFM_OK;
}
