/*
 * proj.h - internal steps of the iterative projective factorization (paper
 * 001) shared by the batch solver, the dual form and the recursive stream.
 * Matrices are column-major: a "basis" B is n x 3 (ld n), E is n x 4 (ld n).
 */
#ifndef SUBSFM_PROJ_H
#define SUBSFM_PROJ_H

#include "core/core.h"

/* Scratch of one depth update (38), reserved by sf_proj_depth_layout(). */
typedef struct sf_proj_depth_scratch {
    double *F;     /* n x 12: column 4k + c is B(:,k) .* E(:,c) */
    double *G;     /* n x 12: F scaled by (h - mu)^(-1/2) */
    double *h;     /* n: row norms^2 of B (the diagonal of (38)) */
    double *K;     /* 12 x 12 secular matrix F^T (D - mu I)^-1 F */
    double *w;     /* 12 eigenvalues */
    double *work;  /* dsyev workspace */
    size_t lwork;
} sf_proj_depth_scratch;

SF_INTERNAL void sf_proj_depth_layout(sf_arena *a, sf_proj_depth_scratch *s, int n);

/* Orthonormal basis Q (n x 3) of the columns (w, w u, w v) of one image with
 * weights w[n] (NULL: all ones) and pixels u[n][2] (stride 2): Gram-Schmidt
 * with re-orthogonalisation. SUBSFM_ERR_DEGENERATE when the columns have rank
 * < 3 (collinear points, or depths that vanish). */
SF_INTERNAL subsfm_status sf_proj_image_basis(double *Q, const double *u, const double *w, int n);

/* The depths of one image (37)-(38): lam[n] (unit norm, positive sum)
 * minimising sum_k ||(I - E E^T) diag(lam) B(:,k)||^2 for the orthonormal image
 * basis B and the orthonormal reconstruction basis E: the smallest eigenvector
 * of diag(h) - F F^T, from the secular equation rho(mu) = 1 where rho is the
 * largest eigenvalue of F^T (diag(h) - mu I)^-1 F. */
SF_INTERNAL subsfm_status sf_proj_depth_update(double *lam, const double *B, const double *E, int n,
                                               const sf_proj_depth_scratch *s);

/* Gauge of a depth array lam[m][n] (row i = image i), see subsfm_proj_depths.
 * Every image row has unit norm on entry. SUBSFM_ERR_NO_CONVERGENCE when a
 * point's depths vanish. */
SF_INTERNAL subsfm_status sf_proj_fix_gauge(double *lam, int m, int n, int depths);

/* max |a - b| / rms(b) over count entries. */
SF_INTERNAL double sf_proj_relative_change(const double *a, const double *b, size_t count);

/* Cameras P[m][3][4] = U_i Lambda_i E (X^+ = E for orthonormal X = E^T) and the
 * sum of squared back-projection errors; SUBSFM_ERR_NO_CONVERGENCE when a
 * back-projected point is at infinity or non-finite. */
SF_INTERNAL subsfm_status sf_proj_cameras(double *P, double *sse, const double *u, const double *lam,
                                          const double *E, int m, int n);

/* sigma-hat (41) from the sum of squared errors: d = 2mn - 3n - 11m + 15; 0
 * when d <= 0. */
SF_INTERNAL double sf_proj_sigma_hat(double sse, int m, int n);

/* 1 when two tracks of u[m][n][2] are equal in every image; idx[n] scratch. */
SF_INTERNAL int sf_proj_has_duplicates(const double *u, int m, int n, int *idx);

/* Threshold on sigma_4(T) (trace T = 3) below which rank(T) < 4. */
#define SF_PROJ_RANK_TOL 1e-10

#endif
