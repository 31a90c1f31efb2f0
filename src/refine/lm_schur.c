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

/* Forced inlining, so that the kernels below are compiled once per constant
 * slot count (their loops then have fixed trip counts and vectorise). */
#if defined(__GNUC__)
#define SF_KERNEL static inline __attribute__((always_inline))
#else
#define SF_KERNEL static inline
#endif

#if defined(__GNUC__) && (defined(__SSE2__) || defined(__aarch64__))
/* Two-lane vectors (GCC's vector extension: SSE2 on x86, NEON on aarch64;
 * targets without two-lane double vectors (i686 without SSE2, armhf,
 * Cortex-M) use the scalar loops). Each kernel below does the same
 * operations in the same order in its vector and scalar forms, so the same
 * bits. Loads and stores go through memcpy, which compiles to unaligned
 * vector moves. */
typedef double sf_v2 __attribute__((vector_size(16)));
#define SF_HAVE_V2 1

SF_KERNEL sf_v2 load2(const double *p)
{
    sf_v2 v;
    memcpy(&v, p, sizeof v);
    return v;
}

SF_KERNEL void store2(double *p, sf_v2 v) { memcpy(p, &v, sizeof v); }
#endif

/* gc += w Jc^T r and uc += w diag(Jc^T Jc) for one observation (rows j0, j1). */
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
            store2(uc + a, load2(uc + a) + w2 * (a0 * a0 + a1 * a1));
        }
        return;
    }
#endif
    for (a = 0; a < nnz; ++a) {
        gc[a] += wt * (j0[a] * r[0] + j1[a] * r[1]);
        uc[a] += wt * (j0[a] * j0[a] + j1[a] * j1[a]);
    }
}

static void camera_gradient(double *gc, double *uc, const double *j0, const double *j1,
                            const double r[2], double wt, int nnz)
{
    switch (nnz) {
    case 6: add_camera_gradient(gc, uc, j0, j1, r, wt, 6); break;
    case 8: add_camera_gradient(gc, uc, j0, j1, r, wt, 8); break;
    case 12: add_camera_gradient(gc, uc, j0, j1, r, wt, 12); break;
    default: add_camera_gradient(gc, uc, j0, j1, r, wt, nnz); break;
    }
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
            for (a = 0; a < nnz; ++a) gc[a] += wt * (j0[a] * r[0] + j1[a] * r[1]);
        }
    }
}

double sf_lm_normal_equations(const sf_lm_problem *pb, const sf_lm_loss *loss, int gradient_only,
                               sf_lm_work *w)
{
    const int nnz = pb->nnz, np = pb->np;
    const sf_lm_obs *ob = pb->obs;
    double wss = 0.0;
    int p, i, a, b;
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
            for (a = 0; a < 3; ++a) {
                gp[a] += wt * (jp[a] * r[0] + jp[3 + a] * r[1]);
                for (b = 0; b <= a; ++b) V[3 * a + b] += wt * (jp[a] * jp[b] + jp[3 + a] * jp[3 + b]);
            }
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
static void point_rhs(const sf_lm_problem *pb, sf_lm_work *w, int p)
{
    const int nnz = pb->nnz;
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
        for (a = 0; a < nnz; ++a) rb[a] += j0[a] * e0 + j1[a] * e1;
    }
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
 * nnz contiguous entries. */
SF_KERNEL void add_pair_block(double *restrict B, const double *restrict jk,
                              const double *restrict jl, const double N[4], const int nnz)
{
    double t0[SF_LM_MAX_CAM_NNZ], t1[SF_LM_MAX_CAM_NNZ];
    int a, b;
    for (b = 0; b < nnz; ++b) {
        t0[b] = N[0] * jl[b] + N[1] * jl[nnz + b];
        t1[b] = N[2] * jl[b] + N[3] * jl[nnz + b];
    }
    for (a = 0; a < nnz; ++a) {
        const double u0 = jk[a], u1 = jk[nnz + a];
        double *restrict row = B + (size_t)a * nnz;
        for (b = 0; b < nnz; ++b) row[b] += u0 * t0[b] + u1 * t1[b];
    }
}

#ifdef SF_HAVE_V2
/* add_pair_block() for an even nnz in two-lane vectors (the same operations
 * in the same order, so the same bits). */
SF_KERNEL void add_pair_block_v2(double *restrict B, const double *restrict jk,
                                 const double *restrict jl, const double N[4], const int nnz)
{
    const int h = nnz / 2;
    const sf_v2 n0 = { N[0], N[0] }, n1 = { N[1], N[1] }, n2 = { N[2], N[2] }, n3 = { N[3], N[3] };
    sf_v2 t0[SF_LM_MAX_CAM_NNZ / 2], t1[SF_LM_MAX_CAM_NNZ / 2];
    int a, q;
    for (q = 0; q < h; ++q) {
        const sf_v2 a0 = load2(jl + 2 * q), a1 = load2(jl + nnz + 2 * q);
        t0[q] = n0 * a0 + n1 * a1;
        t1[q] = n2 * a0 + n3 * a1;
    }
    for (a = 0; a < nnz; ++a) {
        const sf_v2 u0 = { jk[a], jk[a] }, u1 = { jk[nnz + a], jk[nnz + a] };
        double *restrict row = B + (size_t)a * nnz;
        /* written out (h is a constant after inlining): t0, t1 stay in registers */
#define SF_ROW_PAIR(q)                                                                        \
        if ((q) < h) {                                                                        \
            sf_v2 r = load2(row + 2 * (q));                                                   \
            r += u0 * t0[(q) < h ? (q) : 0] + u1 * t1[(q) < h ? (q) : 0];                     \
            memcpy(row + 2 * (q), &r, sizeof r);                                              \
        }
        SF_ROW_PAIR(0) SF_ROW_PAIR(1) SF_ROW_PAIR(2) SF_ROW_PAIR(3) SF_ROW_PAIR(4) SF_ROW_PAIR(5)
#undef SF_ROW_PAIR
    }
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
            if (nnz % 2 == 0)
                add_pair_block_v2(camera_block(w, nnz, ik, il), w->Jc + 2 * (size_t)nnz * k,
                                  w->Jc + 2 * (size_t)nnz * l, N, nnz);
            else
#endif
                add_pair_block(camera_block(w, nnz, ik, il), w->Jc + 2 * (size_t)nnz * k,
                               w->Jc + 2 * (size_t)nnz * l, N, nnz);
        }
    }
}

/* point_pairs() for the slot counts of the problems: 6 (calibrated), 8
 * (planar, padded), 12 (projective, padded); any other count works too. */
static void accumulate_point_pairs(const sf_lm_problem *pb, sf_lm_work *w, int p)
{
    switch (pb->nnz) {
    case 6: point_pairs(pb, w, p, 6); break;
    case 8: point_pairs(pb, w, p, 8); break;
    case 12: point_pairs(pb, w, p, 12); break;
    default: point_pairs(pb, w, p, pb->nnz); break;
    }
}

/* U_i += w Jc^T Jc for one observation of camera i: the pair kernel with N = w I. */
static void add_camera_gram(double *U, const double *jc, double wt, int nnz)
{
    const double N[4] = { wt, 0.0, 0.0, wt };
    switch (nnz) {
#ifdef SF_HAVE_V2
    case 6: add_pair_block_v2(U, jc, jc, N, 6); break;
    case 8: add_pair_block_v2(U, jc, jc, N, 8); break;
    case 12: add_pair_block_v2(U, jc, jc, N, 12); break;
#endif
    default: add_pair_block(U, jc, jc, N, nnz); break;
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

/* Which form of the Schur term costs less when every camera sees every point
 * (n_f free cameras): the pairs, n_f (n_f + 1) / 2 products Jc_k^T N Jc_l per
 * point (2 nnz^2 + 4 nnz multiply-adds each, add_pair_block_v2), or the
 * panels' rank-3 update of the lower triangle of S (3 nc (nc + 1) / 2 per
 * point, core's fixed-order syrk kernel). Weights: instructions per
 * multiply-add measured with callgrind at 20 x 8 (pairs 2.3, panels 4.3).
 * The pairs win for the calibrated (nnz 6) and projective (12) problems at
 * every size measured, the panels for the planar one (nnz 8, of which two
 * are the normal's unknowns shared by every camera). */
#define LM_PAIR_INSTR_PER_MAC 2.3
#define LM_PANEL_INSTR_PER_MAC 4.3

int sf_lm_panels_cheaper(const sf_lm_problem *pb)
{
    double free_cams = 0.0, pairs, panels;
    int i, a;
    for (i = 0; i < pb->nf; ++i)
        for (a = 0; a < pb->nnz; ++a)
            if (pb->cam_index[(size_t)i * pb->nnz + a] >= 0) {
                free_cams += 1.0;
                break;
            }
    pairs = free_cams * (free_cams + 1.0) / 2.0 * (2.0 * pb->nnz * pb->nnz + 4.0 * pb->nnz);
    panels = 1.5 * (double)pb->nc * (pb->nc + 1.0);
    return LM_PANEL_INSTR_PER_MAC * panels < LM_PAIR_INSTR_PER_MAC * pairs;
}

/* ---- dense visibility: S = U + mu Dc - A A^T by panels of points ----------
 * When every camera sees every point the pairs of observations of a point
 * cover the whole reduced system, and the Schur term can be formed as in the
 * dense Schur complement (where sf_lm_panels_cheaper says so): A_p = sum_k
 * Jc_k^T G_k (nc x 3, the camera slots scattered through cam_index) for
 * SF_LM_PANEL_POINTS points side by side, and one rank-3B update S -= A A^T
 * (syrk). Memory O(nc) for the panel;
 * U, which does not depend on the damping, was summed by camera in
 * sf_lm_normal_equations. */

/* S := U (lower triangle, gathered from the camera blocks Ub). */
static void gather_camera_grams(const sf_lm_problem *pb, sf_lm_work *w)
{
    const int nnz = pb->nnz;
    const size_t nc = (size_t)pb->nc;
    int i, a, b;
    zero(w->S, nc * nc);
    for (i = 0; i < pb->nf; ++i) {
        const int *idx = pb->cam_index + (size_t)i * nnz;
        const double *U = w->Ub + (size_t)i * nnz * nnz;
        if (!w->free_cam[i]) continue;
        for (a = 0; a < nnz; ++a)
            for (b = 0; b < nnz; ++b)
                if (idx[a] >= 0 && idx[b] >= 0 && idx[a] >= idx[b])
                    w->S[(size_t)idx[a] + (size_t)idx[b] * nc] += U[(size_t)a * nnz + b];
    }
}

/* Columns 3q .. 3q + 2 of the panel := A_p = sum_k Jc_k^T G_k (nc x 3). */
static void panel_columns(const sf_lm_problem *pb, sf_lm_work *w, int p, int q)
{
    const int nnz = pb->nnz;
    const size_t nc = (size_t)pb->nc;
    const sf_lm_obs *ob = pb->obs;
    double *A = w->panel + 3 * (size_t)q * nc;
    size_t k;
    int a, c;
    zero(A, 3 * nc);
    for (k = ob->first[p]; k < ob->first[p + 1]; ++k) {
        const int *idx = pb->cam_index + (size_t)ob->cam[k] * nnz;
        const double *G = w->G + 6 * k, *j0 = w->Jc + 2 * (size_t)nnz * k, *j1 = j0 + nnz;
        if (!w->free_cam[ob->cam[k]]) continue;
        for (a = 0; a < nnz; ++a) {
            if (idx[a] < 0) continue;
            for (c = 0; c < 3; ++c) A[(size_t)c * nc + (size_t)idx[a]] += j0[a] * G[c] + j1[a] * G[3 + c];
        }
    }
}

/* dp_p = -L_p^{-T} (h_p + sum_k G_k^T Jc_k dc_k). */
static void back_substitute_point(const sf_lm_problem *pb, sf_lm_work *w, int p)
{
    const int nnz = pb->nnz;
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

/* S dc = -gc + (the points' parts in rhsb) with S's Cholesky factor in
 * place, then the points' steps. */
static subsfm_status solve_factored_system(const sf_lm_problem *pb, sf_lm_work *w)
{
    const int nc = pb->nc, nnz = pb->nnz;
    subsfm_status st;
    int p, i, j, a;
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
    for (p = 0; p < pb->np; ++p) back_substitute_point(pb, w, p);
    return SUBSFM_OK;
}

subsfm_status sf_lm_damped_step(const sf_lm_problem *pb, double mu, sf_lm_work *w)
{
    const int nc = pb->nc, nnz = pb->nnz, nf = pb->nf;
    subsfm_status st;
    int p, j, q = 0;
    if (w->dense) gather_camera_grams(pb, w);
    else zero(w->Sb, (size_t)nf * (size_t)(nf + 1) / 2 * (size_t)nnz * nnz);
    zero(w->rhsb, (size_t)nf * nnz);
    for (p = 0; p < pb->np; ++p) {
        if (!eliminate_point(pb, mu, w, p)) return SUBSFM_ERR_RANK_DEFICIENT;
        if (!w->dense) {
            accumulate_point_pairs(pb, w, p);
            continue;
        }
        panel_columns(pb, w, p, q++);
        if (q == SF_LM_PANEL_POINTS || p == pb->np - 1) {
            sf_syrk_lower('N', nc, 3 * q, -1.0, w->panel, nc, 1.0, w->S, nc);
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
