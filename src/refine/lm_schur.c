/* lm_schur.c - the normal equations of the refinement engine and its damped
 * step by the Schur complement of the point blocks, over the list of the
 * observations made (refine.h, sf_lm_obs).
 *
 * With weights w_k = rho'(s_k), observation k = (camera i, point p), its
 * Jacobians Jc_k (2 x nnz, the camera's slots) and Jp_k (2 x 3):
 *     U = sum_k w_k Jc_k^T Jc_k,  W_p = sum_k w_k Jc_k^T Jp_k,  V_p = sum_k w_k Jp_k^T Jp_k,
 *     gc = sum_k w_k Jc_k^T r_k,  gp = sum_k w_k Jp_k^T r_k,
 * gathered from the camera slots into the nc unknowns through cam_index. With
 * V_p + mu Dp = L_p L_p^T, G_k = w_k Jp_k L_p^{-T} (2 x 3) and h_p = L_p^{-1} gp,
 * the reduced camera system (lm.c, top) is
 *     S = U + mu Dc - sum_p sum_{k, l in p} Jc_k^T G_k G_l^T Jc_l,
 *     S dc = -gc + sum_k Jc_k^T G_k h_p,   dp_p = -L_p^{-T} (h_p + sum_k G_k^T Jc_k dc_k):
 * the point's 2 x 2 products G_k G_l^T make each camera pair's block (i, j) a
 * product through a 2 x 2 matrix, N_kl = w_k I [k = l] - G_k G_l^T, so the
 * work per point is that of its pairs of observations, O(sum_p n_p^2 nnz^2),
 * and the memory O(n_obs nnz + nf^2 nnz^2): no nc x 3 np matrix. The blocks
 * live in a lower block triangle over the cameras, contiguous nnz x nnz each
 * (the loops over a block run over contiguous rows), and are gathered into
 * the nc x nc system once per step. */
#include "refine.h"
#include "lm_kernels.h"
#include "core/linalg.h"
#include <float.h>
#include <math.h>
#include <string.h>

/* Floor of the Marquardt scaling, relative to the largest diagonal entry. */
#define LM_DIAG_FLOOR 1e-12

static void zero(double *v, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) v[i] = 0.0;
}

double sf_lm_loss_weight(const sf_lm_loss *l, double s)
{
    switch (l->type) {
    case SUBSFM_LOSS_HUBER: return s <= l->c2 ? 1.0 : sqrt(l->c2 / s);
    case SUBSFM_LOSS_CAUCHY: return 1.0 / (1.0 + s / l->c2);
    default: return 1.0;
    }
}

/* Block (i, j), i >= j, of the lower block triangle of camera pairs. */
static double *camera_block(const sf_lm_work *w, int nnz, int i, int j)
{
    return w->Sb + ((size_t)i * (size_t)(i + 1) / 2 + (size_t)j) * (size_t)nnz * nnz;
}

/* out[idx[a]] += v[a] over the camera's slots that are unknowns. */
static void scatter_slots(double *out, const int *idx, const double *v, int nnz)
{
    int a;
    for (a = 0; a < nnz; ++a)
        if (idx[a] >= 0) out[idx[a]] += v[a];
}

/* Marquardt's scaling: the diagonal of J^T w J, floored so that a parameter
 * the data barely see still gets a positive damping. */
static void scaling_diagonal(const sf_lm_problem *pb, sf_lm_work *w)
{
    const int nc = pb->nc, np = pb->np;
    double dmax = 0.0, floor_v;
    int j, p, a;
    for (j = 0; j < nc; ++j) dmax = fmax(dmax, w->Uc[j]);
    for (p = 0; p < np; ++p)
        for (a = 0; a < 3; ++a) dmax = fmax(dmax, w->V[9 * (size_t)p + 4 * a]);
    floor_v = fmax(dmax * LM_DIAG_FLOOR, DBL_MIN);
    for (j = 0; j < nc; ++j) w->Dc[j] = fmax(w->Uc[j], floor_v);
    for (p = 0; p < np; ++p)
        for (a = 0; a < 3; ++a) w->Dp[3 * p + a] = fmax(w->V[9 * (size_t)p + 4 * a], floor_v);
}

/* gc += w Jc^T r and (uc != NULL) uc += w diag(Jc^T Jc) for one observation
 * (rows j0, j1). */
SF_KERNEL void add_camera_gradient(double *restrict gc, double *restrict uc,
                                   const double *restrict j0, const double *restrict j1,
                                   const double r[2], double wt, const int nnz)
{
    int a;
#ifdef SF_HAVE_V2
    if (nnz % 2 == 0) {
        const sf_v2 w2 = { wt, wt }, r0 = { r[0], r[0] }, r1 = { r[1], r[1] };
        for (a = 0; a < nnz; a += 2) {
            const sf_v2 a0 = load2(j0 + a), a1 = load2(j1 + a);
            store2(gc + a, load2(gc + a) + w2 * (a0 * r0 + a1 * r1));
            if (uc != NULL) store2(uc + a, load2(uc + a) + w2 * (a0 * a0 + a1 * a1));
        }
        return;
    }
#endif
    for (a = 0; a < nnz; ++a) {
        gc[a] += wt * (j0[a] * r[0] + j1[a] * r[1]);
        if (uc != NULL) uc[a] += wt * (j0[a] * j0[a] + j1[a] * j1[a]);
    }
}

/* gc += w Jc^T r alone (a chord step's gradient). */
SF_KERNEL void add_camera_gradient_only(double *restrict gc, const double *restrict j0,
                                        const double *restrict j1, const double r[2], double wt,
                                        const int nnz)
{
    add_camera_gradient(gc, NULL, j0, j1, r, wt, nnz);
}

/* The two for the problem's slot count. */
static void camera_gradient(double *gc, double *uc, const double *j0, const double *j1,
                            const double r[2], double wt, int nnz)
{
    SF_BY_SLOT_COUNT(nnz, add_camera_gradient, gc, uc, j0, j1, r, wt)
}

static void camera_gradient_only(double *gc, const double *j0, const double *j1, const double r[2],
                                 double wt, int nnz)
{
    SF_BY_SLOT_COUNT(nnz, add_camera_gradient_only, gc, j0, j1, r, wt)
}

static void add_camera_gram(double *U, const double *jc, double wt, int nnz);

/* gc from the camera slots' sums gcb. */
static void gather_gradient(const sf_lm_problem *pb, sf_lm_work *w)
{
    int i;
    zero(w->gc, (size_t)pb->nc);
    for (i = 0; i < pb->nf; ++i)
        scatter_slots(w->gc, pb->cam_index + (size_t)i * pb->nnz, w->gcb + (size_t)i * pb->nnz, pb->nnz);
}

/* The weights and the gradient alone (gp, gcb; zeroed by the caller), for a
 * chord step (lm.c): the same sums as the full normal equations. */
static void gradient_terms(const sf_lm_problem *pb, const sf_lm_loss *loss, sf_lm_work *w,
                           double *wss)
{
    const int nnz = pb->nnz;
    const sf_lm_obs *ob = pb->obs;
    int p, a;
    for (p = 0; p < pb->np; ++p) {
        double *gp = w->gp + 3 * (size_t)p;
        size_t k;
        for (k = ob->first[p]; k < ob->first[p + 1]; ++k) {
            const double *r = w->r + 2 * k, *jp = w->Jp + 6 * k;
            const double *j0 = w->Jc + 2 * (size_t)nnz * k, *j1 = j0 + nnz;
            double s = r[0] * r[0] + r[1] * r[1], wt = sf_lm_loss_weight(loss, s);
            double *gc = w->gcb + (size_t)ob->cam[k] * nnz;
            w->weight[k] = wt;
            *wss += wt * s;
            for (a = 0; a < 3; ++a) gp[a] += wt * (jp[a] * r[0] + jp[3 + a] * r[1]);
            if (!w->free_cam[ob->cam[k]]) continue;
            camera_gradient_only(gc, j0, j1, r, wt, nnz);
        }
    }
}

double sf_lm_normal_equations(const sf_lm_problem *pb, const sf_lm_loss *loss, int gradient_only,
                               sf_lm_work *w)
{
    const int nnz = pb->nnz, np = pb->np;
    const sf_lm_obs *ob = pb->obs;
    double wss = 0.0;
    int p, i, a;
    zero(w->gp, 3 * (size_t)np);
    zero(w->gcb, (size_t)pb->nf * nnz);
    if (gradient_only) {
        gradient_terms(pb, loss, w, &wss);
        gather_gradient(pb, w);
        return wss;
    }
    zero(w->V, 9 * (size_t)np);
    zero(w->ucb, (size_t)pb->nf * nnz);
    if (w->dense) zero(w->Ub, (size_t)pb->nf * nnz * nnz);
    for (p = 0; p < np; ++p) {
        double *V = w->V + 9 * (size_t)p, *gp = w->gp + 3 * (size_t)p;
        size_t k;
        for (k = ob->first[p]; k < ob->first[p + 1]; ++k) {
            const double *r = w->r + 2 * k, *jp = w->Jp + 6 * k;
            const double *j0 = w->Jc + 2 * (size_t)nnz * k, *j1 = j0 + nnz;
            double s = r[0] * r[0] + r[1] * r[1], wt = sf_lm_loss_weight(loss, s);
            double *gc = w->gcb + (size_t)ob->cam[k] * nnz, *uc = w->ucb + (size_t)ob->cam[k] * nnz;
            w->weight[k] = wt;
            wss += wt * s;
            for (a = 0; a < 3; ++a) gp[a] += wt * (jp[a] * r[0] + jp[3 + a] * r[1]);
            /* the lower triangle (a >= b), written out */
#define SF_V_ENTRY(a, b) V[3 * (a) + (b)] += wt * (jp[a] * jp[b] + jp[3 + (a)] * jp[3 + (b)])
            SF_V_ENTRY(0, 0); SF_V_ENTRY(1, 0); SF_V_ENTRY(1, 1);
            SF_V_ENTRY(2, 0); SF_V_ENTRY(2, 1); SF_V_ENTRY(2, 2);
#undef SF_V_ENTRY
            if (!w->free_cam[ob->cam[k]]) continue;
            camera_gradient(gc, uc, j0, j1, r, wt, nnz);
            if (w->dense) add_camera_gram(w->Ub + (size_t)ob->cam[k] * nnz * nnz, j0, wt, nnz);
        }
        V[1] = V[3]; /* V_p is symmetric: its lower triangle summed, the upper copied */
        V[2] = V[6];
        V[5] = V[7];
    }
    gather_gradient(pb, w);
    zero(w->Uc, (size_t)pb->nc);
    for (i = 0; i < pb->nf; ++i)
        scatter_slots(w->Uc, pb->cam_index + (size_t)i * nnz, w->ucb + (size_t)i * nnz, nnz);
    scaling_diagonal(pb, w);
    return wss;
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

/* y = s L^{-1} b (forward substitution) and y = L^{-T} b (back substitution). */
static void lower_solve3(double y[3], const double L[9], const double b[3], double s)
{
    y[0] = s * b[0] / L[0];
    y[1] = (s * b[1] - L[3] * y[0]) / L[4];
    y[2] = (s * b[2] - L[6] * y[0] - L[7] * y[1]) / L[8];
}

static void lower_t_solve3(double y[3], const double L[9], const double b[3])
{
    y[2] = b[2] / L[8];
    y[1] = (b[1] - L[7] * y[2]) / L[4];
    y[0] = (b[0] - L[3] * y[1] - L[6] * y[2]) / L[0];
}

/* h_p = L_p^{-1} gp_p and point p's part of the right-hand side, sum_k
 * Jc_k^T G_k h_p, from the factor L_p and the G_k in the workspace. */
SF_KERNEL void point_rhs_n(const sf_lm_problem *pb, sf_lm_work *w, int p, const int nnz)
{
    const sf_lm_obs *ob = pb->obs;
    double *h = w->h + 3 * (size_t)p;
    size_t k;
    int a;
    lower_solve3(h, w->L + 9 * (size_t)p, w->gp + 3 * (size_t)p, 1.0);
    for (k = ob->first[p]; k < ob->first[p + 1]; ++k) {
        const double *G = w->G + 6 * k, *j0 = w->Jc + 2 * (size_t)nnz * k, *j1 = j0 + nnz;
        double e0, e1, *rb;
        if (!w->free_cam[ob->cam[k]]) continue;
        e0 = G[0] * h[0] + G[1] * h[1] + G[2] * h[2];
        e1 = G[3] * h[0] + G[4] * h[1] + G[5] * h[2];
        rb = w->rhsb + (size_t)ob->cam[k] * nnz;
#ifdef SF_HAVE_V2
        if (nnz % 2 == 0) {
            const sf_v2 f0 = { e0, e0 }, f1 = { e1, e1 };
            for (a = 0; a < nnz; a += 2)
                store2(rb + a, load2(rb + a) + (load2(j0 + a) * f0 + load2(j1 + a) * f1));
            continue;
        }
#endif
        for (a = 0; a < nnz; ++a) rb[a] += j0[a] * e0 + j1[a] * e1;
    }
}

/* point_rhs_n() for the problem's slot count (the same operations). */
static void point_rhs(const sf_lm_problem *pb, sf_lm_work *w, int p)
{
    SF_BY_SLOT_COUNT(pb->nnz, point_rhs_n, pb, w, p)
}

/* Point p's damped block factor L_p, the G_k of its observations and its
 * part of the right-hand side (point_rhs). 0 if the damped block is not
 * positive definite. */
static int eliminate_point(const sf_lm_problem *pb, double mu, sf_lm_work *w, int p)
{
    const sf_lm_obs *ob = pb->obs;
    double M[9], *L = w->L + 9 * (size_t)p;
    size_t k;
    int a;
    for (a = 0; a < 9; ++a) M[a] = w->V[9 * (size_t)p + a];
    for (a = 0; a < 3; ++a) M[4 * a] += mu * w->Dp[3 * p + a];
    if (!cholesky3(L, M)) return 0;
    for (k = ob->first[p]; k < ob->first[p + 1]; ++k) {
        lower_solve3(w->G + 6 * k, L, w->Jp + 6 * k, w->weight[k]);
        lower_solve3(w->G + 6 * k + 3, L, w->Jp + 6 * k + 3, w->weight[k]);
    }
    point_rhs(pb, w, p);
    return 1;
}

/* Block (i_k, i_l) += Jc_k^T N Jc_l, N the 2 x 2 matrix of the pair; rows of
 * nnz contiguous entries. lower: a block on the diagonal of S (k = l, or
 * U_i), symmetric, of which only the lower triangle is read (the gathers):
 * row a's entries up to a, rounded up to the two-lane pair, are formed. */
SF_KERNEL void add_pair_block(double *restrict B, const double *restrict jk,
                              const double *restrict jl, const double N[4], const int nnz,
                              const int lower)
{
    double t0[SF_LM_MAX_CAM_NNZ], t1[SF_LM_MAX_CAM_NNZ];
    int a, b;
    for (b = 0; b < nnz; ++b) {
        t0[b] = N[0] * jl[b] + N[1] * jl[nnz + b];
        t1[b] = N[2] * jl[b] + N[3] * jl[nnz + b];
    }
    for (a = 0; a < nnz; ++a) {
        const double u0 = jk[a], u1 = jk[nnz + a];
        const int end = lower ? a + 1 : nnz;
        double *restrict row = B + (size_t)a * nnz;
        for (b = 0; b < end; ++b) row[b] += u0 * t0[b] + u1 * t1[b];
    }
}

#ifdef SF_HAVE_V2
/* add_pair_block() for an even nnz in two-lane vectors (the same operations
 * in the same order, so the same bits). */
SF_KERNEL void add_pair_block_v2(double *restrict B, const double *restrict jk,
                                 const double *restrict jl, const double N[4], const int nnz,
                                 const int lower)
{
    const int h = nnz / 2;
    const sf_v2 n0 = { N[0], N[0] }, n1 = { N[1], N[1] }, n2 = { N[2], N[2] }, n3 = { N[3], N[3] };
    sf_v2 t0[SF_LM_MAX_CAM_NNZ / 2], t1[SF_LM_MAX_CAM_NNZ / 2];
    int q;
    for (q = 0; q < h; ++q) {
        const sf_v2 a0 = load2(jl + 2 * q), a1 = load2(jl + nnz + 2 * q);
        t0[q] = n0 * a0 + n1 * a1;
        t1[q] = n2 * a0 + n3 * a1;
    }
    /* written out (nnz and lower are constants after inlining): t0, t1 stay
     * in registers and every test below folds away */
#define SF_ROW_PAIR(a, q)                                                                     \
    if ((q) < h && (!lower || 2 * (q) <= (a))) {                                              \
        double *restrict row = B + (size_t)(a) * nnz;                                         \
        sf_v2 r = load2(row + 2 * (q));                                                       \
        r += u0 * t0[(q) < h ? (q) : 0] + u1 * t1[(q) < h ? (q) : 0];                         \
        memcpy(row + 2 * (q), &r, sizeof r);                                                  \
    }
#define SF_ROW(a)                                                                             \
    if ((a) < nnz) {                                                                          \
        const sf_v2 u0 = { jk[(a) < nnz ? (a) : 0], jk[(a) < nnz ? (a) : 0] };                \
        const sf_v2 u1 = { jk[nnz + ((a) < nnz ? (a) : 0)], jk[nnz + ((a) < nnz ? (a) : 0)] };\
        SF_ROW_PAIR(a, 0) SF_ROW_PAIR(a, 1) SF_ROW_PAIR(a, 2)                                 \
        SF_ROW_PAIR(a, 3) SF_ROW_PAIR(a, 4) SF_ROW_PAIR(a, 5)                                 \
    }
    SF_ROW(0) SF_ROW(1) SF_ROW(2) SF_ROW(3) SF_ROW(4) SF_ROW(5)
    SF_ROW(6) SF_ROW(7) SF_ROW(8) SF_ROW(9) SF_ROW(10) SF_ROW(11)
#undef SF_ROW
#undef SF_ROW_PAIR
}
#endif

/* U - (Schur term) of point p over its pairs of observations by moving
 * cameras, N_kl = w_k I [k = l] - G_k G_l^T (top of file). */
SF_KERNEL void point_pairs(const sf_lm_problem *pb, sf_lm_work *w, int p, const int nnz)
{
    const sf_lm_obs *ob = pb->obs;
    size_t k, l;
    for (k = ob->first[p]; k < ob->first[p + 1]; ++k) {
        const int ik = ob->cam[k];
        const double *Gk = w->G + 6 * k;
        if (!w->free_cam[ik]) continue;
        for (l = ob->first[p]; l <= k; ++l) {
            const int il = ob->cam[l];
            const double *Gl = w->G + 6 * l;
            double N[4];
            if (!w->free_cam[il]) continue;
            N[0] = -(Gk[0] * Gl[0] + Gk[1] * Gl[1] + Gk[2] * Gl[2]);
            N[1] = -(Gk[0] * Gl[3] + Gk[1] * Gl[4] + Gk[2] * Gl[5]);
            N[2] = -(Gk[3] * Gl[0] + Gk[4] * Gl[1] + Gk[5] * Gl[2]);
            N[3] = -(Gk[3] * Gl[3] + Gk[4] * Gl[4] + Gk[5] * Gl[5]);
            if (l == k) {
                N[0] += w->weight[k];
                N[3] += w->weight[k];
            }
#ifdef SF_HAVE_V2
            if (nnz % 2 == 0) {
                if (l == k)
                    add_pair_block_v2(camera_block(w, nnz, ik, il), w->Jc + 2 * (size_t)nnz * k,
                                      w->Jc + 2 * (size_t)nnz * l, N, nnz, 1);
                else
                    add_pair_block_v2(camera_block(w, nnz, ik, il), w->Jc + 2 * (size_t)nnz * k,
                                      w->Jc + 2 * (size_t)nnz * l, N, nnz, 0);
            } else
#endif
                add_pair_block(camera_block(w, nnz, ik, il), w->Jc + 2 * (size_t)nnz * k,
                               w->Jc + 2 * (size_t)nnz * l, N, nnz, l == k);
        }
    }
}

/* point_pairs() for the problem's slot count. */
static void accumulate_point_pairs(const sf_lm_problem *pb, sf_lm_work *w, int p)
{
    SF_BY_SLOT_COUNT(pb->nnz, point_pairs, pb, w, p)
}

/* U_i += w Jc^T Jc for one observation of camera i: the pair kernel with N = w I. */
static void add_camera_gram(double *U, const double *jc, double wt, int nnz)
{
    const double N[4] = { wt, 0.0, 0.0, wt };
    switch (nnz) {
#ifdef SF_HAVE_V2
    case 6: add_pair_block_v2(U, jc, jc, N, 6, 1); break;
    case 8: add_pair_block_v2(U, jc, jc, N, 8, 1); break;
    case 12: add_pair_block_v2(U, jc, jc, N, 12, 1); break;
#endif
    default: add_pair_block(U, jc, jc, N, nnz, 1); break;
    }
}

/* The lower triangle of S (column-major) from the camera blocks, through
 * cam_index; a slot pair of two cameras that share an unknown (the planar
 * normal) lands on S's diagonal from both halves of the symmetric sum. When
 * every unknown has one slot (w->injective) each entry of the lower triangle
 * is one entry of one block: written once, S is not zeroed (its upper
 * triangle is never read). */
static void gather_reduced_system(const sf_lm_problem *pb, sf_lm_work *w)
{
    const int nnz = pb->nnz;
    const size_t nc = (size_t)pb->nc;
    int i, j, a, b;
    if (!w->injective) zero(w->S, nc * nc);
    for (i = 0; i < pb->nf; ++i) {
        const int *ri = pb->cam_index + (size_t)i * nnz;
        if (!w->free_cam[i]) continue;
        for (j = 0; j <= i; ++j) {
            const int *cj = pb->cam_index + (size_t)j * nnz;
            const double *B = camera_block(w, nnz, i, j);
            if (!w->free_cam[j]) continue;
            for (a = 0; a < nnz; ++a) {
                size_t r = (size_t)ri[a];
                if (ri[a] < 0) continue;
                for (b = 0; b < nnz; ++b) {
                    size_t c = (size_t)cj[b];
                    double v = B[(size_t)a * nnz + b], *e;
                    if (cj[b] < 0 || (i == j && r < c)) continue; /* a diagonal block counts once */
                    e = r >= c ? w->S + r + c * nc : w->S + c + r * nc;
                    if (w->injective) *e = v;
                    else *e += r == c && i != j ? 2.0 * v : v;
                }
            }
        }
    }
}

/* dp_p = -L_p^{-T} (h_p + sum_k G_k^T Jc_k dc_k). */
SF_KERNEL void back_substitute_point_n(const sf_lm_problem *pb, sf_lm_work *w, int p, const int nnz)
{
    const sf_lm_obs *ob = pb->obs;
    double b[3];
    size_t k;
    int a;
    for (a = 0; a < 3; ++a) b[a] = -w->h[3 * (size_t)p + a];
    for (k = ob->first[p]; k < ob->first[p + 1]; ++k) {
        const double *G = w->G + 6 * k, *j0 = w->Jc + 2 * (size_t)nnz * k, *j1 = j0 + nnz;
        const double *d = w->dcb + (size_t)ob->cam[k] * nnz;
        double v0 = 0.0, v1 = 0.0;
        if (!w->free_cam[ob->cam[k]]) continue;
        for (a = 0; a < nnz; ++a) {
            v0 += j0[a] * d[a];
            v1 += j1[a] * d[a];
        }
        for (a = 0; a < 3; ++a) b[a] -= G[a] * v0 + G[3 + a] * v1;
    }
    lower_t_solve3(w->dp + 3 * (size_t)p, w->L + 9 * (size_t)p, b);
}

/* The points' steps, back_substitute_point_n() with a constant slot count. */
static void back_substitute_points(const sf_lm_problem *pb, sf_lm_work *w)
{
    int p;
    for (p = 0; p < pb->np; ++p) {
        SF_BY_SLOT_COUNT(pb->nnz, back_substitute_point_n, pb, w, p)
    }
}

/* S dc = -gc + (the points' parts in rhsb) with S's Cholesky factor in
 * place, then the points' steps. */
static subsfm_status solve_factored_system(const sf_lm_problem *pb, sf_lm_work *w)
{
    const int nc = pb->nc, nnz = pb->nnz;
    subsfm_status st;
    int i, j, a;
    for (j = 0; j < nc; ++j) w->rhs[j] = -w->gc[j];
    for (i = 0; i < pb->nf; ++i) scatter_slots(w->rhs, pb->cam_index + (size_t)i * nnz, w->rhsb + (size_t)i * nnz, nnz);
    st = sf_cholesky_solve(nc, 1, w->S, nc, w->rhs, nc);
    if (st != SUBSFM_OK) return st;
    for (j = 0; j < nc; ++j) w->dc[j] = w->rhs[j];
    for (i = 0; i < pb->nf; ++i)
        for (a = 0; a < nnz; ++a) {
            int c = pb->cam_index[(size_t)i * nnz + a];
            w->dcb[(size_t)i * nnz + a] = c < 0 ? 0.0 : w->dc[c];
        }
    back_substitute_points(pb, w);
    return SUBSFM_OK;
}

subsfm_status sf_lm_damped_step(const sf_lm_problem *pb, double mu, sf_lm_work *w)
{
    const int nc = pb->nc, nnz = pb->nnz, nf = pb->nf;
    subsfm_status st;
    int p, j, q = 0;
    if (w->dense) sf_lm_panel_start(pb, w);
    else zero(w->Sb, (size_t)nf * (size_t)(nf + 1) / 2 * (size_t)nnz * nnz);
    zero(w->rhsb, (size_t)nf * nnz);
    for (p = 0; p < pb->np; ++p) {
        if (!eliminate_point(pb, mu, w, p)) return SUBSFM_ERR_RANK_DEFICIENT;
        if (!w->dense) {
            accumulate_point_pairs(pb, w, p);
            continue;
        }
        sf_lm_panel_add(pb, w, p, q++);
        if (q == SF_LM_PANEL_POINTS || p == pb->np - 1) {
            sf_lm_panel_subtract(pb, w, q);
            q = 0;
        }
    }
    if (!w->dense) gather_reduced_system(pb, w);
    for (j = 0; j < nc; ++j) w->S[(size_t)j * nc + j] += mu * w->Dc[j];
    st = sf_cholesky(nc, w->S, nc);
    if (st != SUBSFM_OK) return st;
    return solve_factored_system(pb, w);
}

subsfm_status sf_lm_chord_step(const sf_lm_problem *pb, sf_lm_work *w)
{
    int p;
    zero(w->rhsb, (size_t)pb->nf * pb->nnz);
    for (p = 0; p < pb->np; ++p) point_rhs(pb, w, p);
    return solve_factored_system(pb, w);
}
