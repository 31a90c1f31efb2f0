/* sb_refit_structured.c - the structured Gauss-Newton step of the refit
 * (sb_refit.c): the normal equations in zeta and the motion eliminated
 * point by point, O(np) per step, no np x np matrix. */
#include "smallbase/sb_internal.h"
#include "smallbase/sb_refit.h"
#include "core/linalg.h"
#include <math.h>
#include <string.h>

/* ---- The structured Gauss-Newton step (FREE, and BASIS with r = 1, 2) -------------------------
 *
 * The normal equations of the refit in zeta (np) and the motion parameters m
 * (qm: Tw for FREE, (V, M) for BASIS) are
 *   [N_zz  E   ] [dz]   [g_z]      N_zz = Dz - W W^T + mu u u^T,  W = [B_k^T Q1]_k,
 *   [E^T   N_mm] [dm] = [g_m],     E = [B_k^T P Phi Dt_k]_k (np x qm),
 * Dz_p = sum_k |B_k row p|^2, u = zeta / |zeta| the gauge direction with its
 * penalty mu, N_mm (qm x qm) the motion block. None of the np x np matrices is
 * formed, and the low rank does not grow with the frames: B_k row p is
 * M_p t_k with M_p = [-1 0 x_p; 0 -1 y_p], so the row p of B_k^T K (K = Q1 or
 * P Phi, 2np x 3, rows K_p 2 x 3) is t_k^T (M_p^T K_p). With G_p = M_p^T (Q1)_p,
 * F_p = M_p^T (P Phi)_p (3 x 3 each) and R R^T = sum_k t_k t_k^T (R 3 x 3):
 *   W W^T = W' W'^T,  W'_p = R^T G_p (9 entries),   E_p = Le vec(F_p) (Le qm x 9),
 * so the point block Z = [W' | vec F | u | g_z] has 20 columns for any nf.
 * Eliminating dz: with M0 = Dz - W' W'^T, Y = Dz^-1/2 Z and H = Y^T Y (20 x 20),
 *   M0^-1 = Dz^-1 + Dz^-1 W' C^-1 W'^T Dz^-1,   C = I - W'^T Dz^-1 W' (9 x 9, Woodbury),
 * so every form a^T M0^-1 b over the columns [F u g_z] is H_ab + H_aw C^-1 H_wb;
 * Sherman-Morrison adds mu u u^T; the Schur complement
 * S = N_mm - Le (F^T N_zz^-1 F) Le^T (qm x qm, Cholesky) gives dm, and
 * dz = N_zz^-1 (g_z - E dm) point by point. Cost O(np (n + 20^2)) per step,
 * memory O(np).
 *
 * Why this elimination order: N_zz alone is well conditioned (the gauge
 * direction (zeta, -Tw) of the full system mixes zeta and m, so it is not a
 * near-null vector of N_zz), so C is as well; the Schur complement onto zeta of
 * the dense path (D - L L^T) is singular up to the gauge penalty, and a Woodbury
 * solve of it would go through a near-singular capacitance. The damping, the
 * gauge weight mu and the penalties are those of the dense normal equations
 * (FREE: Dz and A3 scaled by 1 + lambda; BASIS: every diagonal entry), so the
 * steps agree with them to rounding. A point with Dz_p = 0 to rounding (at the
 * focus of expansion of every translation) does not enter the cost: it is left
 * out of the step (dz_p = 0). */

/* Doubles of the structured step's work: Z (20 np), Dz, |W_p|^2, dh (np each),
 * P Phi (6np), residual (2np); H (400), C (81), X (99), Q (121), Le (9 qm),
 * N_mm, S (qm^2 each), Le Q (10 qm), g_m, dm (qm), coefficients (20), R (9), eigenvalues (3),
 * the 3 x 3 dsyev work. */
size_t sf_sb_sg_doubles(int np, int n, int mode, int r, int *ov)
{
    const size_t qm = (size_t)sf_sb_motion_nparams(n, mode, r);
    size_t lw = 0, total;
    if (sf_sym_eig_lwork('V', 3, &lw) != SUBSFM_OK) *ov = 1;
    total = sf_size_mul((size_t)np, SG_Z + 11, ov);
    return sf_size_add(total, 400 + 81 + 99 + 121 + 9 * qm + 2 * qm * qm + 12 * qm + SG_Z + 12 + lw, ov);
}

void sf_sb_sg_layout(sg_system *s, double *work, size_t doubles, int np, int n, int mode, int r)
{
    const int qm = sf_sb_motion_nparams(n, mode, r);
    s->np = np;
    s->n = n;
    s->qm = qm;
    s->mode = mode;
    s->r = r;
    s->Z = work;
    s->Dz = s->Z + (size_t)np * SG_Z;
    s->w2 = s->Dz + np;
    s->dh = s->w2 + np;
    s->phi = s->dh + np;
    s->f = s->phi + 6 * (size_t)np;
    s->H = s->f + 2 * (size_t)np;
    s->C = s->H + 400;
    s->X = s->C + 81;
    s->Q = s->X + 99;
    s->Le = s->Q + 121;
    s->Nmm = s->Le + 9 * (size_t)qm;
    s->S = s->Nmm + (size_t)qm * qm;
    s->T1 = s->S + (size_t)qm * qm;
    s->gm = s->T1 + 10 * (size_t)qm;
    s->dm = s->gm + qm;
    s->coef = s->dm + qm;
    s->R = s->coef + SG_Z;
    s->ev = s->R + 9;
    s->work = s->ev + 3;
    s->lwork = doubles - (size_t)(s->work - work);
}

/* The rows of column i of sf_sb_motion_jacobian's Dt that can be nonzero:
 * FREE, row i; BASIS, the V_ba column (i = 3b + a) row a, the m_kb columns
 * every row. */
static int dt_row_lo(int i, int r, int mode)
{
    if (mode == SF_SB_REFIT_FREE) return i;
    return i < 3 * r ? i % 3 : 0;
}

static int dt_row_hi(int i, int r, int mode)
{
    if (mode == SF_SB_REFIT_FREE) return i;
    return i < 3 * r ? i % 3 : 2;
}

/* PtP := Phi^T Phi (3 x 3) of the m-row phi in one pass: each entry the
 * bits of sf_dot of its two columns (a_i b_i and b_i a_i are the same). */
static void phi_gram(double PtP[9], const double *phi, size_t m)
{
    const double *p0 = phi, *p1 = phi + m, *p2 = phi + 2 * m;
    double s00 = 0.0, s10 = 0.0, s20 = 0.0, s11 = 0.0, s21 = 0.0, s22 = 0.0;
    size_t i;
    for (i = 0; i < m; ++i) {
        s00 += p0[i] * p0[i]; s10 += p1[i] * p0[i]; s20 += p2[i] * p0[i];
        s11 += p1[i] * p1[i]; s21 += p2[i] * p1[i]; s22 += p2[i] * p2[i];
    }
    PtP[0] = s00; PtP[1] = s10; PtP[2] = s20;
    PtP[3] = s10; PtP[4] = s11; PtP[5] = s21;
    PtP[6] = s20; PtP[7] = s21; PtP[8] = s22;
}

/* f := r_k = A_k - P B(t_k) zeta and pr := Phi^T f: the flow B(t_k) zeta
 * with its dot products with Q1 taken as it is formed, then the projection,
 * the residual and Phi^T r in one pass (every sum in the order of
 * sf_sb_project_rotation_out and sf_dot: the same bits). */
static void frame_residual(double *f, double pr[3], const double t[3], const double *theta, const double *ak,
                           const double *phi, const double *q1, const double *xs, const double *ys, int np)
{
    const size_t m = (size_t)2 * np;
    const double *qa = q1, *qb = q1 + m, *qc = q1 + 2 * m, *f0 = phi, *f1 = phi + m, *f2 = phi + 2 * m;
    double pa = 0.0, pb = 0.0, pc = 0.0, r0 = 0.0, r1 = 0.0, r2 = 0.0;
    size_t i;
    int p;
    for (p = 0; p < np; ++p) {
        const double v = theta[p] * (t[2] * xs[p] - t[0]);
        f[p] = v;
        pa += qa[p] * v; pb += qb[p] * v; pc += qc[p] * v;
    }
    for (p = 0; p < np; ++p) {
        const double v = theta[p] * (t[2] * ys[p] - t[1]);
        f[np + p] = v;
        pa += qa[np + p] * v; pb += qb[np + p] * v; pc += qc[np + p] * v;
    }
    for (i = 0; i < m; ++i) {
        const double ri = ak[i] - (f[i] - (pa * qa[i] + pb * qb[i] + pc * qc[i]));
        f[i] = ri;
        r0 += f0[i] * ri; r1 += f1[i] * ri; r2 += f2[i] * ri;
    }
    pr[0] = r0; pr[1] = r1; pr[2] = r2;
}

/* Z, Dz, |W_p|^2, Le, N_mm and g_m at theta (Tw its translations), undamped;
 * the BASIS gauge weight and penalties (as the dense normal equations of the
 * test reference). */
subsfm_status sf_sb_sg_assemble(sg_system *s, const double *theta, const double *Tw, int r, const double *A,
                                 const double *q1, const double *xs, const double *ys)
{
    const int np = s->np, n = s->n, qm = s->qm;
    const size_t m = (size_t)2 * np;
    double *uc = s->Z + (size_t)18 * np, *gz = s->Z + (size_t)19 * np;
    double Dt[36], TT[9] = { 0 }, znorm, trace = 0.0;
    int idx[12], k, p, a, b, c, i, j;
    subsfm_status st;
    memset(s->Z, 0, sizeof(double) * (size_t)np * SG_Z);
    memset(s->Dz, 0, sizeof(double) * np);
    memset(s->Nmm, 0, sizeof(double) * (size_t)qm * qm);
    memset(s->gm, 0, sizeof(double) * qm);
    memset(s->Le, 0, sizeof(double) * 9 * (size_t)qm);
    sf_sb_projected_phi(s->phi, theta, q1, xs, ys, np);
    phi_gram(s->PtP, s->phi, m);
    for (k = 0; k < n; ++k) {
        const double *t = Tw + 3 * k, *ak = A + (size_t)k * m;
        double pr[3], *f = s->f;
        int qk = sf_sb_motion_jacobian(Dt, idx, theta, k, np, s->mode, r);
        for (a = 0; a < 3; ++a)
            for (b = 0; b < 3; ++b) TT[a + 3 * b] += t[a] * t[b];
        /* residual r_k = A_k - P B(t_k) zeta, and pr = Phi^T r_k */
        frame_residual(f, pr, t, theta, ak, s->phi, q1, xs, ys, np);
        for (p = 0; p < np; ++p) {
            double al = t[2] * xs[p] - t[0], be = t[2] * ys[p] - t[1];
            s->Dz[p] += al * al + be * be;
            gz[p] += al * f[p] + be * f[np + p]; /* B^T P r = B^T r */
        }
        for (i = 0; i < qk; ++i) {
            /* the sums over the rows of Dt skip its structural zeros (a V
             * column has one nonzero row): each accumulator starts at +0 and
             * a zero term leaves it unchanged, so the bits are the dense sums' */
            const int ilo = dt_row_lo(i, r, s->mode), ihi = dt_row_hi(i, r, s->mode);
            double acc = 0.0;
            for (a = ilo; a <= ihi; ++a) acc += Dt[a + 3 * i] * pr[a];
            s->gm[idx[i] - np] += acc;
            if (s->mode == SF_SB_REFIT_FREE) continue; /* Le = T^T (x) I3, N_mm = I (x) PtP: implicit */
            /* E_p(idx_i) += (t_k^T F_p) Dt(:, i) = sum_ac t_a Dt(c, i) F_p(a, c) */
            for (a = 0; a < 3; ++a)
                for (c = ilo; c <= ihi; ++c) s->Le[(idx[i] - np) + (size_t)(3 * a + c) * qm] += t[a] * Dt[c + 3 * i];
            for (j = 0; j < qk; ++j) {
                const int jlo = dt_row_lo(j, r, s->mode), jhi = dt_row_hi(j, r, s->mode);
                double v = 0.0;
                for (a = ilo; a <= ihi; ++a)
                    for (b = jlo; b <= jhi; ++b) v += Dt[a + 3 * i] * s->PtP[a + 3 * b] * Dt[b + 3 * j];
                s->Nmm[(idx[i] - np) + (size_t)(idx[j] - np) * qm] += v;
            }
        }
    }
    memcpy(s->TT, TT, sizeof TT);
    s->Tw = Tw;
    /* R R^T = sum_k t_k t_k^T: its Cholesky factor when well conditioned (general
     * motion), else R = V diag(sqrt(max(ev, 0))) from the eigenvectors */
    memcpy(s->R, TT, sizeof TT);
    if (sf_cholesky(3, s->R, 3) != SUBSFM_OK || !(s->R[8] > 1e-6 * s->R[0] && s->R[4] > 1e-6 * s->R[0])) {
        memcpy(s->R, TT, sizeof TT);
        st = sf_sym_eig('V', 3, s->R, 3, s->ev, s->work, s->lwork);
        if (st != SUBSFM_OK) return st;
        for (j = 0; j < 3; ++j) {
            double sq = s->ev[j] > 0.0 ? sqrt(s->ev[j]) : 0.0;
            for (a = 0; a < 3; ++a) s->R[a + 3 * j] *= sq;
        }
    } else {
        s->R[3] = s->R[6] = s->R[7] = 0.0; /* the upper triangle held TT */
    }
    s->dzmax = s->sum_dz = s->sum_w2 = 0.0;
    memset(s->KF, 0, sizeof s->KF);
    znorm = sf_dot(theta, theta, np);
    for (p = 0; p < np; ++p) {
        const double x = xs[p], y = ys[p];
        double G[9], w = 0.0;
        for (c = 0; c < 3; ++c) {
            const double qx = q1[p + c * m], qy = q1[np + p + c * m];
            const double fx = s->phi[p + c * m], fy = s->phi[np + p + c * m];
            /* rows of M_p^T K_p: -K_x, -K_y, x K_x + y K_y */
            G[c] = -qx; G[3 + c] = -qy; G[6 + c] = x * qx + y * qy;
            s->Z[p + (size_t)(9 + c) * np] = -fx;
            s->Z[p + (size_t)(12 + c) * np] = -fy;
            s->Z[p + (size_t)(15 + c) * np] = x * fx + y * fy;
        }
        for (j = 0; j < 3; ++j)
            for (c = 0; c < 3; ++c) {
                double v = s->R[3 * j] * G[c] + s->R[3 * j + 1] * G[3 + c] + s->R[3 * j + 2] * G[6 + c];
                s->Z[p + (size_t)(3 * j + c) * np] = v;
                w += v * v;
            }
        s->w2[p] = w;
        s->dh[p] = 1.0;
        s->sum_dz += s->Dz[p];
        s->sum_w2 += w;
        if (s->mode == SF_SB_REFIT_FREE) {
            /* KF += F_p^T TT F_p */
            double TF[9];
            for (a = 0; a < 3; ++a)
                for (c = 0; c < 3; ++c)
                    TF[a + 3 * c] = TT[a] * s->Z[p + (size_t)(9 + c) * np] + TT[a + 3] * s->Z[p + (size_t)(12 + c) * np] +
                                    TT[a + 6] * s->Z[p + (size_t)(15 + c) * np];
            for (a = 0; a < 3; ++a)
                for (c = 0; c < 3; ++c)
                    s->KF[a + 3 * c] += s->Z[p + (size_t)(9 + a) * np] * TF[3 * c] +
                                        s->Z[p + (size_t)(12 + a) * np] * TF[1 + 3 * c] +
                                        s->Z[p + (size_t)(15 + a) * np] * TF[2 + 3 * c];
        }
        trace += s->Dz[p] - w;
        uc[p] = theta[p] / sqrt(znorm);
        if (s->Dz[p] > s->dzmax) s->dzmax = s->Dz[p];
    }
    s->mu = 0.0;
    if (s->mode == SF_SB_REFIT_BASIS) {
        /* mu = the mean diagonal entry of the full normal equations; the GL(r)
         * gauge of (V, M) penalised along V X, as the dense normal equations did */
        const double *Vc = theta + np;
        double vn = sf_dot(Vc, Vc, 3 * (size_t)r);
        for (i = 0; i < qm; ++i) trace += s->Nmm[i + (size_t)i * qm];
        s->mu = trace / (np + qm);
        for (b = 0; b < r; ++b)
            for (a = 0; a < 3; ++a)
                for (c = 0; c < 3; ++c) {
                    double v = 0.0;
                    for (i = 0; i < r; ++i) v += Vc[3 * i + a] * Vc[3 * i + c];
                    s->Nmm[3 * b + a + (size_t)(3 * b + c) * qm] += s->mu * v / vn;
                }
    }
    return SUBSFM_OK;
}

/* The FREE gauge weight of the dense path: the mean diagonal of its Schur
 * complement, Dz_p (1 + lambda) - |W_p|^2 - sum_k e_kp^T A3^-1 e_kp with
 * e_kp = F_p^T t_k, i.e. (sum Dz (1 + lambda) - sum |W_p|^2 - tr(A3^-1 KF)) / np,
 * KF = sum_p F_p^T (sum_k t_k t_k^T) F_p (from sg_assemble). */
static subsfm_status sg_free_mu(const sg_system *s, double lambda, double *mu)
{
    double A3i[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 }, A3[9], tr = 0.0;
    int i;
    for (i = 0; i < 9; ++i) A3[i] = s->PtP[i] * (i % 4 == 0 ? 1.0 + lambda : 1.0);
    if (!sf_sb_solve_spd3(A3, A3i, 3)) return SUBSFM_ERR_RANK_DEFICIENT;
    for (i = 0; i < 9; ++i) tr += A3i[i] * s->KF[i]; /* both symmetric */
    *mu = (s->sum_dz * (1.0 + lambda) - s->sum_w2 - tr) / s->np;
    return SUBSFM_OK;
}

/* FREE: dm = S^-1 (g_m - Le Qn_Fg) without forming the 3n x 3n Schur complement
 * S = I_n (x) A3 - Le QF Le^T (QF = Qn_FF = F^T N_zz^-1 F, 9 x 9): Le = T^T (x) I3
 * (row (k, c), column (a, c): t_ka), so with QF = L L^T and U = Le L,
 * S^-1 = A^-1 + A^-1 U K^-1 U^T A^-1, K = I - L^T (TT (x) A3^-1) L (9 x 9), since
 * Le^T (I_n (x) A3^-1) Le = TT (x) A3^-1. O(n) besides 9 x 9 algebra. Reads the
 * Sherman-Morrison-updated Q; writes s->dm. */
static subsfm_status sg_free_motion_step(sg_system *s, double lambda)
{
    enum { RC = 11, IG = 10 };
    const int n = s->n;
    double A3[9], A3i[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 }, L[81], K[81], v9[9], w9[9];
    int i, j, k, a, c, d;
    for (i = 0; i < 9; ++i) A3[i] = s->PtP[i] * (i % 4 == 0 ? 1.0 + lambda : 1.0);
    if (!sf_sb_solve_spd3(A3, A3i, 3)) return SUBSFM_ERR_RANK_DEFICIENT;
    for (j = 0; j < 9; ++j)
        for (i = 0; i < 9; ++i) L[i + 9 * j] = s->Q[i + RC * j];
    if (sf_cholesky(9, L, 9) != SUBSFM_OK) return SUBSFM_ERR_RANK_DEFICIENT;
    for (j = 0; j < 9; ++j)
        for (i = j + 1; i < 9; ++i) L[j + 9 * i] = 0.0; /* the strict upper triangle held QF */
    /* K = I - L^T M9 L, M9[(a,c),(b,d)] = TT_ab A3i_cd */
    {
        double ML[81];
        for (j = 0; j < 9; ++j) {
            /* column j of L as the 3 x 3 matrix L_j(b, d): M9 L_j = TT L_j A3i (A3i symmetric) */
            const double *Lj = L + 9 * j;
            double TL[9];
            for (a = 0; a < 3; ++a)
                for (d = 0; d < 3; ++d)
                    TL[3 * a + d] = s->TT[a] * Lj[d] + s->TT[a + 3] * Lj[3 + d] + s->TT[a + 6] * Lj[6 + d];
            for (a = 0; a < 3; ++a)
                for (c = 0; c < 3; ++c)
                    ML[(3 * a + c) + 9 * j] = TL[3 * a] * A3i[3 * c] + TL[3 * a + 1] * A3i[1 + 3 * c] + TL[3 * a + 2] * A3i[2 + 3 * c];
        }
        for (j = 0; j < 9; ++j)
            for (i = j; i < 9; ++i) {
                double acc = 0.0;
                for (k = 0; k < 9; ++k) acc += L[k + 9 * i] * ML[k + 9 * j];
                K[i + 9 * j] = (i == j ? 1.0 : 0.0) - acc;
            }
    }
    if (sf_cholesky(9, K, 9) != SUBSFM_OK) return SUBSFM_ERR_RANK_DEFICIENT;
    /* y1 = A^-1 (g_m - Le Qn_Fg), block k: A3i (g_k - sum_a t_ka Qn_Fg(a, .)) */
    for (k = 0; k < n; ++k) {
        const double *tk = s->Tw + 3 * k;
        double r[3];
        for (c = 0; c < 3; ++c)
            r[c] = s->gm[3 * k + c] - (tk[0] * s->Q[c + RC * IG] + tk[1] * s->Q[3 + c + RC * IG] + tk[2] * s->Q[6 + c + RC * IG]);
        for (c = 0; c < 3; ++c) s->dm[3 * k + c] = A3i[c] * r[0] + A3i[c + 3] * r[1] + A3i[c + 6] * r[2];
    }
    /* w = K^-1 L^T Le^T y1, then dm = y1 + A^-1 Le L w */
    for (i = 0; i < 9; ++i) v9[i] = 0.0;
    for (k = 0; k < n; ++k)
        for (a = 0; a < 3; ++a)
            for (c = 0; c < 3; ++c) v9[3 * a + c] += s->Tw[3 * k + a] * s->dm[3 * k + c];
    for (i = 0; i < 9; ++i) {
        double acc = 0.0;
        for (k = 0; k < 9; ++k) acc += L[k + 9 * i] * v9[k];
        w9[i] = acc;
    }
    (void)sf_cholesky_solve(9, 1, K, 9, w9, 9);
    for (i = 0; i < 9; ++i) {
        double acc = 0.0;
        for (k = 0; k <= i; ++k) acc += L[i + 9 * k] * w9[k];
        v9[i] = acc;
    }
    for (k = 0; k < n; ++k) {
        const double *tk = s->Tw + 3 * k;
        double r[3];
        for (c = 0; c < 3; ++c) r[c] = tk[0] * v9[c] + tk[1] * v9[3 + c] + tk[2] * v9[6 + c];
        for (c = 0; c < 3; ++c) s->dm[3 * k + c] += A3i[c] * r[0] + A3i[c + 3] * r[1] + A3i[c + 6] * r[2];
    }
    return SUBSFM_OK;
}

/* The damped step delta = [dz; dm] of the assembled system. */
subsfm_status sf_sb_sg_solve(sg_system *s, double *delta, double lambda)
{
    enum { RC = 11, IU = 9, IG = 10 }; /* rest columns F (0..8), u, g_z */
    const int np = s->np, qm = s->qm;
    double *uc = s->Z + (size_t)18 * np, mu = s->mu, den, coef, phi9[9], qu[RC];
    int p, i, j;
    subsfm_status st;
    if (s->mode == SF_SB_REFIT_FREE) {
        st = sg_free_mu(s, lambda, &mu);
        if (st != SUBSFM_OK) return st;
    }
    /* the damped diagonal Delta, and Z := Delta^-1/2 Z */
    for (p = 0; p < np; ++p) {
        double dl, h = 0.0;
        if (s->dh[p] == 0.0) continue; /* left out at an earlier damping */
        if (s->Dz[p] > SB_UNOBSERVED * s->dzmax) {
            double u = uc[p] / s->dh[p];
            dl = s->mode == SF_SB_REFIT_FREE ? s->Dz[p] * (1.0 + lambda)
                                             : s->Dz[p] + lambda * (s->Dz[p] - s->w2[p] + mu * u * u);
            h = dl > 0.0 ? 1.0 / sqrt(dl) : 0.0;
        }
        if (h != s->dh[p]) {
            double ratio = h / s->dh[p];
            for (j = 0; j < SG_Z; ++j) s->Z[p + (size_t)j * np] *= ratio;
            s->dh[p] = h;
        }
    }
    sf_syrk_lower('T', SG_Z, np, 1.0, s->Z, np, 0.0, s->H, SG_Z);
    /* C = I - W'^T Delta^-1 W' */
    for (j = 0; j < 9; ++j)
        for (i = j; i < 9; ++i) s->C[i + 9 * j] = (i == j ? 1.0 : 0.0) - s->H[i + SG_Z * j];
    if (sf_cholesky(9, s->C, 9) != SUBSFM_OK) return SUBSFM_ERR_RANK_DEFICIENT;
    /* X = C^-1 H_w,rest; Q = H_rest,rest + H_rest,w X (= rest^T M0^-1 rest) */
    for (j = 0; j < RC; ++j)
        for (i = 0; i < 9; ++i) s->X[i + 9 * j] = s->H[(9 + j) + SG_Z * i];
    (void)sf_cholesky_solve(9, RC, s->C, 9, s->X, 9);
    for (j = 0; j < IG; ++j) { /* the lower triangle without Q_gg (not used), then mirrored */
        double *qj = s->Q + RC * j;
        int k;
        for (i = j; i < RC; ++i) qj[i] = s->H[(9 + i) + SG_Z * (9 + j)];
        for (k = 0; k < 9; ++k) {
            const double *hk = s->H + 9 + SG_Z * k, x = s->X[k + 9 * j];
            for (i = j; i < RC; ++i) qj[i] += hk[i] * x;
        }
        for (i = j + 1; i < RC; ++i) s->Q[j + RC * i] = qj[i];
    }
    /* Sherman-Morrison for + mu u u^T: Qn = Q - mu Q_.u Q_u. / (1 + mu Q_uu) */
    den = 1.0 + mu * s->Q[IU + RC * IU];
    if (!(den > 0.0)) return SUBSFM_ERR_RANK_DEFICIENT;
    for (i = 0; i < RC; ++i) qu[i] = s->Q[i + RC * IU];
    for (j = 0; j < RC; ++j)
        for (i = 0; i < RC; ++i) s->Q[i + RC * j] -= mu * qu[i] * qu[j] / den;
    if (s->mode == SF_SB_REFIT_FREE) {
        st = sg_free_motion_step(s, lambda);
        if (st != SUBSFM_OK) return st;
    } else {
        /* S = N_mm (damped) - Le Qn_FF Le^T (lower half), rhs = g_m - Le Qn_Fg; T1 = Le Qn_F. */
        /* Le's V rows (3b + a) are zero outside its columns 3c + a (sg_assemble):
         * those terms are skipped, each sum otherwise in the same order (an
         * accumulator from +0 is unchanged by a zero term: the same bits) */
        const int v_rows = 3 * s->r;
        memset(s->T1, 0, sizeof(double) * 10 * (size_t)qm);
        for (j = 0; j < 10; ++j) {
            double *tj = s->T1 + (size_t)j * qm;
            int k;
            for (k = 0; k < 9; ++k) {
                const double *lk = s->Le + (size_t)k * qm, v = s->Q[k + RC * (j < 9 ? j : IG)];
                for (i = k % 3; i < v_rows; i += 3) tj[i] += lk[i] * v;
                for (i = v_rows; i < qm; ++i) tj[i] += lk[i] * v;
            }
        }
        for (j = 0; j < qm; ++j) {
            double *sj = s->S + (size_t)j * qm;
            int k;
            for (i = j; i < qm; ++i) sj[i] = s->Nmm[i + (size_t)j * qm];
            sj[j] *= 1.0 + lambda;
            for (k = 0; k < 9; ++k) {
                const double *tk = s->T1 + (size_t)k * qm, l = s->Le[j + (size_t)k * qm];
                if (j < v_rows && j % 3 != k % 3) continue; /* l = 0 */
                for (i = j; i < qm; ++i) sj[i] -= tk[i] * l;
            }
            s->dm[j] = s->gm[j] - s->T1[j + (size_t)9 * qm];
        }
        st = sf_cholesky(qm, s->S, qm);
        if (st == SUBSFM_OK) st = sf_cholesky_solve(qm, 1, s->S, qm, s->dm, qm);
        if (st != SUBSFM_OK) return st;
    }
    /* dz = N_zz^-1 (g_z - E dm), E dm = vec(F) . phi9 with phi9 = Le^T dm:
     * Delta^-1/2 Z [v; -phi9; -coef; 1] */
    if (s->mode == SF_SB_REFIT_FREE) {
        int k, a, c;
        for (j = 0; j < 9; ++j) phi9[j] = 0.0;
        for (k = 0; k < s->n; ++k)
            for (a = 0; a < 3; ++a)
                for (c = 0; c < 3; ++c) phi9[3 * a + c] += s->Tw[3 * k + a] * s->dm[3 * k + c];
    } else {
        for (j = 0; j < 9; ++j) phi9[j] = sf_dot(s->Le + (size_t)j * qm, s->dm, qm);
    }
    coef = s->Q[IU + RC * IG];
    for (j = 0; j < 9; ++j) coef -= s->Q[IU + RC * j] * phi9[j];
    coef *= mu; /* mu u^T M0^-1 x / (1 + mu u^T M0^-1 u): Qn's u row is Q's over den */
    for (i = 0; i < 9; ++i) {
        double v = s->X[i + 9 * IG] - coef * s->X[i + 9 * IU];
        for (j = 0; j < 9; ++j) v -= s->X[i + 9 * j] * phi9[j];
        s->coef[i] = v;
        s->coef[9 + i] = -phi9[i];
    }
    s->coef[18] = -coef;
    s->coef[19] = 1.0;
    memset(delta, 0, sizeof(double) * np);
    for (j = 0; j < SG_Z; ++j) {
        const double *zc = s->Z + (size_t)j * np, cv = s->coef[j];
        for (p = 0; p < np; ++p) delta[p] += zc[p] * cv;
    }
    for (p = 0; p < np; ++p) delta[p] *= s->dh[p];
    memcpy(delta + np, s->dm, sizeof(double) * qm);
    return SUBSFM_OK;
}
