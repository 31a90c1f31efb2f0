/*
 * planar_structured.h - the homogeneous systems of the planar methods (paper
 * 000 section 3: (5) with V fixed, (8), (10), (13), (15)) as a diagonal minus
 * a low-rank term, and the smallest eigenvector of such a matrix without
 * forming it (internal; docs/planar.md "Scale").
 *
 * Every system's normal equations have the form
 *       G = [ D - J J^T   F  ]      D diagonal (k), J k x c, F k x e, e <= 3,
 *           [ F^T         I_e]
 * (e = 3 only for (13), whose last unknowns are the normal pi), possibly with
 * a known exact eigenvector u of G (the extra solution of (8)) left out.
 * The systems of (5), (8) and (10) are diagonal minus rank 10 (one V or b),
 * 15 (several V's) or 10 m (m b's); (15) is per point a 3 x 3 block minus
 * rank 10, the blocks rotated to diagonal here (sf_planar_intersection_system);
 * (13) has D - J J^T of rank 15 and F = the coupling to pi. Their null vector
 * is found as the dense path found it: inverse iteration with the shift
 * 1e-12 max(diag G), from the vector of ones, 60 steps to a change below
 * 1e-14, now applying (G + shift)^-1 by Woodbury (the capacitance
 * C = I - Y^T Y, Y = (D + shift)^-1/2 [J, F / sqrt(1 + shift)], after the
 * pi block is eliminated); when it does not settle, the secular equation of
 * the smallest eigenpair (the dense path called dsyev):
 *       M(lambda) = diag(I_c, (1 - lambda) I_e, 0_u) - K^T (D - lambda)^-1 K,
 *       K = [J, F, u],  z = (D - lambda)^-1 K c  for M(lambda) c = 0,
 * whose eigenvalues all decrease in lambda; the root of its (u ? 2nd : 1st)
 * smallest eigenvalue below min(D, 1) is the smallest eigenvalue of G (left
 * out of u). Cost O(k (c + e)^2) for the capacitance plus O(k (c + e)) per
 * inverse-iteration step; memory O(k (c + e)). A small system with many
 * columns (k + e <= 64 and k about q or fewer: (10) at 20 points has 30) is
 * cheaper with G formed: it then is, in the capacitance's slot, and the
 * inverse iteration runs on its Cholesky factor (the dense path's own way).
 */
#ifndef SUBSFM_SMALLBASE_PLANAR_STRUCTURED_H
#define SUBSFM_SMALLBASE_PLANAR_STRUCTURED_H

#include "core/core.h"

/* Most columns of K the layout reserves: 10 per b of (10), at most
 * SF_PLANAR_MAX_B (16) b's. */
#define SF_DLR_MAX_COLS 160

/* One system G (see the top) and the solver's scratch. The builders fill
 * k, c, e, rows, d, K and optionally u, start; sf_dlr_smallest scales K in
 * place. */
typedef struct sf_dlr {
    int k, c, e;          /* unknowns of the diagonal part, columns of J, trailing unknowns */
    int rows;             /* rows of the homogeneous system: fewer than its unknowns - 1 is degenerate */
    double *d;            /* k: the diagonal D */
    double *K;            /* k x (c + e), ld k: J, then F */
    const double *u;      /* NULL, or a unit k-vector with G [u; 0] = 0 to leave out (e = 0) */
    double *start;        /* k + e: the first iterate when have_start, else ones */
    int have_start;
    int secular_only;     /* tests: skip the inverse iteration (sf_dlr_layout sets 0) */
    int dropped;          /* coordinates left out (d_p = 0, K row 0) by sf_dlr_smallest's
                             rescue of a localised answer: kept at zero */
    /* scratch (sf_dlr_layout) */
    int kmax, qmax, dense_max;     /* dense_max: most unknowns of the dense small-system path */
    double *dh, *w, *prev, *C, *M, *ev, *kp, *work;
    size_t lwork;
} sf_dlr;

/* The test suite replaces sf_dlr_smallest by a dense reference through this. */
typedef subsfm_status (*sf_dlr_solver)(double *x, sf_dlr *s);

/* Reserves a system of up to kmax unknowns (+3) and qmax columns of K. */
SF_INTERNAL void sf_dlr_layout(sf_arena *a, int kmax, int qmax, sf_dlr *s);

/* x[k + e] := a unit eigenvector of the smallest eigenvalue of G (off u when
 * given). When that eigenvector sits on one coordinate that G barely
 * observes (e = 0, no u: more than half its weight on a p with G_pp below
 * 1e-2 of the mean diagonal; many points put one near where (15) loses
 * Y_z), every coordinate with G_pp below that bound is left out and the
 * system solved again: the answer then has zeros there.
 * Never on the well-observed systems of the paper's tables (no bits change). Statuses: SUBSFM_OK, SUBSFM_ERR_DEGENERATE (too few rows, a zero or
 * non-finite G, no root), SUBSFM_ERR_LAPACK, SUBSFM_ERR_INTERNAL (sizes). K is
 * overwritten (and d where a rescue leaves coordinates out). */
SF_INTERNAL subsfm_status sf_dlr_smallest(double *x, sf_dlr *s);

/* ---- the planar systems ----------------------------------------------------------
 * What a system needs of the frame-0 data: np points (xs, ys), and
 * W = [Q1, S~] (2np x 5, orthonormal), H^T (I - P_S) H = I - W W^T. */
typedef struct sf_planar_frame {
    int np;
    const double *xs, *ys, *w5;
} sf_planar_frame;

/* (5) with every V^i (3 x 2 each, mv of them) fixed, U eliminated: the
 * normal equations sum over i, j of B(v_j^i)^T (I - W W^T) B(v_j^i)
 * = D - J J^T with J = [B(v_j^i)^T W] (10 columns) for one V; for several,
 * B(v)^T W row p is v^T G_p (G_p = M_p^T W_p, 3 x 5), so the sum is
 * G_p^T (sum v v^T) G_q = (R^T G_p)^T (R^T G_q) with R R^T = sum v v^T:
 * 15 columns whatever mv. */
SF_INTERNAL subsfm_status sf_planar_bases_system(sf_dlr *s, const double *Vs, int mv,
                                                 const sf_planar_frame *f);

/* Starts an empty system of np unknowns ((8) and (10) add to it). */
SF_INTERNAL void sf_planar_b_system_start(sf_dlr *s, int np);

/* Adds the two blocks N_b H_a1, N_b H_a2 of (8) / (10), projected off N_b S
 * (U eliminated), for one b: in the per-point coordinates n_p of the
 * complement of range(B(b)) each block is (I - W' W'^T) diag(g(a_j)) with W'
 * the orthonormal basis of [c(Psi), c(S)] (np x 5), so it adds diag(g^2) and
 * the columns g o W' (10 per b). s_full: H^T S (2np x 2). buf: 10 np doubles. */
SF_INTERNAL subsfm_status sf_planar_b_system_add(sf_dlr *s, const double a1[3], const double a2[3],
                                                 const double b[3], const double *s_full,
                                                 const sf_planar_frame *f, double *buf);

/* (15) with U eliminated: G = B_0^T B_0 + B_1^T B_1 - C_0 C_0^T - C_1 C_1^T
 * over [Y_x; Y_y; Y_z] (3np), B^T B per point [2 0 x; 0 1 0; x 0 x^2 + y^2].
 * Each point's (Y_x, Y_z) block is rotated to its eigenvectors so that D is
 * diagonal; rot (2np: cos, sin per point) keeps the rotations for
 * sf_planar_intersection_unrotate. */
SF_INTERNAL void sf_planar_intersection_system(sf_dlr *s, double *rot, const sf_planar_frame *f);
SF_INTERNAL void sf_planar_intersection_unrotate(double *y, const double *rot, int np);

/* (13) given z through the unit bt (2np, the B of the paper in displacement
 * space): unknowns [z; pi], G = [sum_w E_w^T (I - W W^T) E_w, -s_w E_w^T bt;
 * ., I_3] with s = (1, 1, -1): D = 2 + x^2 + y^2, J = [E_w^T W] (15 columns),
 * F = the coupling (np x 3). */
SF_INTERNAL void sf_planar_normal_system(sf_dlr *s, const double *bt, const sf_planar_frame *f);

#endif /* SUBSFM_SMALLBASE_PLANAR_STRUCTURED_H */
