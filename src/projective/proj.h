/*
 * proj.h - internal steps of the iterative projective factorization (paper
 * 001) shared by the batch solver, the dual form and the recursive stream.
 * Matrices are column-major: a "basis" B is n x 3 (ld n), E is n x 4 (ld n).
 */
#ifndef SUBSFM_PROJ_H
#define SUBSFM_PROJ_H

#include "core/core.h"
#include "core/dlr.h"

/* Scratch of one depth update (38), reserved by sf_proj_depth_layout(). */
typedef struct sf_proj_depth_scratch {
    double *G;     /* n x 12: F = [B(:,k) .* E(:,c)] (cold solver), or F scaled
                      by (h - s)^(-1/2) (warm solver) */
    double *h;     /* n: row norms^2 of B (the diagonal of (38)) */
    double *v;     /* n x 3: vectors of the solvers */
    sf_dlr_scratch dlr; /* the cold solver's secular equation (core/dlr.c) */
    double *K;     /* 12 x 12 factor of I - F^T (D - s)^-1 F (warm solver; the
                      same memory as dlr.M, never needed at the same time) */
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

/* The same depths from the previous answer: start[n] the image's previous
 * depths (any scale) and *mu the previous smallest eigenvalue (in; out: the
 * new one). Inverse iteration through Woodbury's identity with a certified
 * shift (proj_depth.c); *mu < 0 or a stall falls back to the secular solve
 * above (which then sets *mu). start may not alias lam. */
SF_INTERNAL subsfm_status sf_proj_depth_update_warm(double *lam, double *mu, const double *start,
                                                    const double *B, const double *E, int n,
                                                    const sf_proj_depth_scratch *s);

/* Scratch of sf_proj_leading_subspace() for an n x c stack, k = min(n, c). */
typedef struct sf_proj_gram {
    double *G;     /* k x k */
    double *ev;    /* 5 */
    double *Z;     /* k x 5 eigenvectors */
    double *C;     /* 4 x c */
    double *work;  /* sf_sym_eig_top workspace for k */
    size_t lwork;
    int *iwork;    /* liwork ints and the 10 of isuppz */
    size_t liwork;
    int *isuppz;
    /* the warm-started block iteration (proj_subspace.c), NULL when the
     * stack is too small for it to pay: */
    double *Q;     /* n x 5: the orthonormal block, kept between calls */
    double *Y;     /* n x 5 */
    double *Zb;    /* c x 5: A^T Q */
    double *X;     /* c x 5: Z V */
} sf_proj_gram;

/* G (c x c, both triangles) := A^T A for A (n x c, ld n), each dot product
 * of two columns summed in a fixed order (two lanes, proj_gram.c). */
SF_INTERNAL void sf_proj_column_gram(double *G, const double *A, int n, int c);

/* 1 when LAPACK's int indexing reaches every entry of the min(n, c)^2 Gram
 * matrix. */
SF_INTERNAL int sf_proj_gram_size_ok(int n, int c);

/* Reserves the scratch of sf_proj_leading_subspace() for an n x c stack
 * (without the block iteration's: g->Q NULL). */
SF_INTERNAL subsfm_status sf_proj_gram_layout(sf_arena *a, sf_proj_gram *g, int n, int c);

/* Then the block iteration's scratch, when min(n, c) >=
 * SF_PROJ_SUBSPACE_MIN_ORDER (g->Q stays NULL otherwise). */
SF_INTERNAL void sf_proj_gram_layout_block(sf_arena *a, sf_proj_gram *g, int n, int c);

/* The four leading left singular vectors of A (n x c, destroyed) into E
 * (n x 4, orthonormal, descending) and the squares gamma4, gamma5 of the
 * fourth and fifth singular values, through the Gram matrix of A's smaller
 * side (proj_gram.c, with its conditioning note). With g->Q, the block of
 * the five leading vectors is stored there for sf_proj_leading_subspace_warm. */
SF_INTERNAL subsfm_status sf_proj_leading_subspace(double *E, double *gamma4, double *gamma5, double *A,
                                                   int n, int c, const sf_proj_gram *g);

/* From this order of the smaller side of the stack the leading subspace
 * is tracked by the warm-started block iteration (the Gram matrix costs
 * about k / 20 of its steps; below, the Gram matrix with its partial or full
 * eigen-solver is as cheap). */
#define SF_PROJ_SUBSPACE_MIN_ORDER 64

/* The same E, gamma4 and an estimate of gamma5 (the fifth Ritz value, a
 * lower bound) by the block iteration from g->Q (n x 5, orthonormal: the
 * previous call's block); A (n x c, its columns orthonormal in groups of
 * three: the stacked image bases) is not changed. Returns 1 when the
 * subspace of E is within the angle tol of the leading one (certified by
 * the residual bound of proj_subspace.c), 0 otherwise (the caller then
 * calls sf_proj_leading_subspace, which refills g->Q). */
SF_INTERNAL int sf_proj_leading_subspace_warm(double *E, double *gamma4, double *gamma5, const double *A,
                                              int n, int c, double tol, const sf_proj_gram *g);

/* gamma5 exactly: the largest eigenvalue of the Gram matrix of A - E E^T A
 * (A is overwritten; full relative accuracy, proj_gram.c). */
SF_INTERNAL subsfm_status sf_proj_residual_largest(double *gamma5, double *A, const double *E, int n, int c,
                                                   const sf_proj_gram *g);

/* The linear (DLT) triangulation's normal matrix: adds to N (4 x 4, both
 * triangles) one view's rows u P_3 - P_1 and v P_3 - P_2, each normalised to
 * unit length (a row that vanishes adds nothing); proj_robust.c. */
SF_INTERNAL void sf_proj_dlt_add_view(double N[16], const double P[12], const double u[2]);

/* Columns of Y (n x k) orthonormalised in place (modified Gram-Schmidt,
 * twice); 0 when a column vanishes. */
SF_INTERNAL int sf_proj_orthonormalise(double *Y, int n, int k);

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

/* The batch solve after the public checks (options read, inputs finite,
 * workspace of sf_proj_dense_workspace_size() bytes for these m, n): the
 * outputs written only on success (status OK or NOT_CONVERGED), *out filled. */
SF_INTERNAL subsfm_status sf_proj_solve_dense(double *P, double *X, double *depths, double *history,
                                              subsfm_proj_info *out, const double *u, int m, int n,
                                              const subsfm_proj_options *o, void *work, size_t work_size);
SF_INTERNAL subsfm_status sf_proj_dense_workspace_size(size_t *bytes, int m, int n,
                                                       const subsfm_proj_options *o);

/* Robust mode (proj_robust.c): the extra workspace bytes, placed before the
 * dense solve's region, and the solve itself (same contract as above). */
SF_INTERNAL size_t sf_proj_robust_extra_bytes(int m, int n, const subsfm_proj_options *o);
SF_INTERNAL subsfm_status sf_proj_solve_robust(double *P, double *X, double *depths, double *history,
                                               subsfm_proj_info *out, const double *u, int m, int n,
                                               const subsfm_proj_options *o, void *work, size_t work_size);

/* Threshold on sigma_4(T) (trace T = 3) below which rank(T) < 4. */
#define SF_PROJ_RANK_TOL 1e-10

#endif
