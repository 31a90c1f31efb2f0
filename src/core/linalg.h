/*
 * linalg.h - the LAPACK layer. Matrices here are column-major with a leading
 * dimension, as LAPACK wants them. Only column-major LAPACKE_*_work entry
 * points are called: they neither allocate nor print. Every function validates
 * its arguments before LAPACK sees them (the reference xerbla stops the
 * process) and maps them to SUBSFM_ERR_INTERNAL, since a bad argument here is
 * a bug of the caller inside subsfm; info > 0 becomes SUBSFM_ERR_LAPACK.
 *
 * Determinism: the routines whose OpenBLAS results depend on its thread
 * count (dsyev, dgemm, dpotrf/dpotrs, dormqr, dgesvd with vectors; measured,
 * docs/determinism.md) are the library's own kernels (kernels.h) behind the
 * same names below; dgels, dgesv and dgesvd without vectors stay on LAPACK (measured thread-independent at the solvers' sizes).
 *
 * Workspace: each routine that needs scratch has a *_lwork query that asks
 * LAPACK itself (lwork = -1) and returns the number of doubles; the caller's
 * layout function reserves them from its arena.
 */
#ifndef SUBSFM_LINALG_H
#define SUBSFM_LINALG_H

#include "core.h"

/* SVD A = U diag(s) V^T of the m x n matrix a (a is destroyed). jobu,
 * jobvt as dgesvd: 'A', 'S', 'O' or 'N'. s has min(m, n) entries,
 * descending. The thin factors by the own Jacobi SVD (sf_kernel_svd); 'O',
 * the full U of a tall or V of a wide matrix, and sizes whose workspace
 * would pass INT_MAX doubles by dgesvd. */
SF_INTERNAL subsfm_status sf_svd_lwork(char jobu, char jobvt, int m, int n, size_t *lwork);
SF_INTERNAL subsfm_status sf_svd(char jobu, char jobvt, int m, int n, double *a, int lda,
                                 double *s, double *u, int ldu, double *vt, int ldvt,
                                 double *work, size_t lwork);

/* Householder QR of the m x n matrix a, m >= n (dgeqrf's storage, the own
 * kernel): R in the upper triangle, the reflectors below it and in
 * tau[min(m,n)]. */
SF_INTERNAL subsfm_status sf_qr_lwork(int m, int n, size_t *lwork);
SF_INTERNAL subsfm_status sf_qr(int m, int n, double *a, int lda, double *tau,
                                double *work, size_t lwork);

/* C := op(Q) C or C op(Q) with Q = H(1)...H(k) from sf_qr (dormqr's contract, own kernel), without
 * forming Q. side 'L' or 'R', trans 'N' or 'T'; c is m x n. `a` holds the k
 * reflectors, of length m (side 'L') or n (side 'R'). */
SF_INTERNAL subsfm_status sf_qr_apply_lwork(char side, char trans, int m, int n, int k,
                                            size_t *lwork);
SF_INTERNAL subsfm_status sf_qr_apply(char side, char trans, int m, int n, int k,
                                      const double *a, int lda, const double *tau,
                                      double *c, int ldc, double *work, size_t lwork);

/* Eigen-decomposition of the symmetric n x n matrix a (dsyev's contract,
 * upper triangle used): eigenvalues w[n] ascending; with jobz 'V' the
 * eigenvectors replace a, column j for w[j] (their signs are arbitrary). Up to
 * SF_SMALL_EIG rows by cyclic Jacobi (measured: dsyev takes ~10k instructions
 * for a 3 x 3, mostly set-up, Jacobi ~3k; at 7 x 7 both ~40k), above it and
 * when the sweeps do not settle by the own tridiagonal QL (tred2 / tql2;
 * 0.62 of dsyev's instructions at 12 x 12, 1.4 at 300). Kept at 3: with Jacobi for the 4 x 4 of a 5-frame window's
 * factorization, corridor frames 6-10 (a planar solve that needs 80-90
 * iterations) were detected linear: that window sits on a knife edge. */
#define SF_SMALL_EIG 3
SF_INTERNAL subsfm_status sf_sym_eig_lwork(char jobz, int n, size_t *lwork);
SF_INTERNAL subsfm_status sf_sym_eig(char jobz, int n, double *a, int lda, double *w,
                                     double *work, size_t lwork);

/* The `count` largest eigenpairs of the symmetric n x n matrix a (dsyevr's
 * RANGE 'I' contract, upper triangle used, a destroyed; computed by the own
 * tridiagonal QL, all pairs, since dsyevr's bits depend on the OpenBLAS
 * thread count): eigenvalues w[count]
 * ascending, eigenvectors in the columns of z (n x count, ldz >= n);
 * isuppz[2 count]. Far cheaper than sf_sym_eig when count << n (the
 * projective reconstruction needs 5 of 3m). */
SF_INTERNAL subsfm_status sf_sym_eig_top_lwork(int n, size_t *lwork, size_t *liwork);
SF_INTERNAL subsfm_status sf_sym_eig_top(int n, int count, double *a, int lda, double *w, double *z,
                                         int ldz, int *isuppz, double *work, size_t lwork, int *iwork,
                                         size_t liwork);

/* Least squares min ||A X - B|| for the full-rank m x n matrix a (dgels,
 * trans 'N'); b is max(m,n) x nrhs and holds X in its first n rows on exit.
 * A rank-deficient a gives SUBSFM_ERR_RANK_DEFICIENT. Up to SF_SMALL_LSTSQ
 * columns and SF_SMALL_LSTSQ_ROWS rows a plain Householder QR (dgels costs
 * ~11k instructions for 37 x 2, mostly set-up); taller problems go to dgels.
 * (On the projective acceleration's 180 000 x 4 system the plain loop is not
 * slower itself, 7.9 vs 10.8 ms, but its rounding sent the n = 5000, m = 36
 * scene of the docs on a path 15% longer; at n = 1000 on a shorter one: not
 * systematic. The cut keeps those systems on dgels, as measured there.) */
#define SF_SMALL_LSTSQ 4
#define SF_SMALL_LSTSQ_ROWS 1024
SF_INTERNAL subsfm_status sf_lstsq_lwork(int m, int n, int nrhs, size_t *lwork);
SF_INTERNAL subsfm_status sf_lstsq(int m, int n, int nrhs, double *a, int lda,
                                   double *b, int ldb, double *work, size_t lwork);

/* Cholesky factorisation of the symmetric positive definite n x n matrix a
 * (lower triangle read, the factor L written over it) and solution of
 * A X = B with it. A matrix that is not positive definite gives
 * SUBSFM_ERR_RANK_DEFICIENT. A plain left-looking loop at every size
 * (measured: OpenBLAS dpotrf spends ~13k instructions on a 20 x 20 factor,
 * mostly in per-column calls, against ~3k here; above 64 rows dpotrf's bits
 * depend on the OpenBLAS thread count, so it is no longer called: 3.7x its
 * instructions at 173 rows, bench/kernels.sh). SF_SMALL_CHOLESKY, the old
 * cut, is where the tests put sizes on both sides. */
#define SF_SMALL_CHOLESKY 64
SF_INTERNAL subsfm_status sf_cholesky(int n, double *a, int lda);
SF_INTERNAL subsfm_status sf_cholesky_solve(int n, int nrhs, const double *a, int lda,
                                            double *b, int ldb);

/* Solve the general n x n system A X = B by LU with partial pivoting (dgesv);
 * ipiv has n entries. A singular a gives SUBSFM_ERR_RANK_DEFICIENT. */
SF_INTERNAL subsfm_status sf_lu_solve(int n, int nrhs, double *a, int lda, int *ipiv,
                                      double *b, int ldb);

/* C := alpha op(A) op(B) + beta C, column-major (cblas_dgemm). transa/transb
 * 'N' or 'T'; C is m x n, the inner dimension k. */
SF_INTERNAL void sf_gemm(char transa, char transb, int m, int n, int k, double alpha,
                         const double *a, int lda, const double *b, int ldb,
                         double beta, double *c, int ldc);

/* C := alpha A A^T + beta C (trans 'N', A n x k) or alpha A^T A + beta C
 * (trans 'T', A k x n), lower triangle of the n x n C only, column-major
 * (cblas_dsyrk). */
SF_INTERNAL void sf_syrk_lower(char trans, int n, int k, double alpha, const double *a, int lda,
                               double beta, double *c, int ldc);

#endif /* SUBSFM_LINALG_H */
