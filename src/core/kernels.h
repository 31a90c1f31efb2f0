/*
 * kernels.h - the library's own dense kernels, behind the LAPACK layer
 * (linalg.h). They replace every BLAS/LAPACK call whose result depends on the
 * BLAS thread count at the sizes the solvers use (measured on OpenBLAS 0.3.21,
 * 1 vs 2 threads: dsyev at every size from 3, dpotrf above 64 rows, dgesvd
 * with singular vectors from about 400 x 13, dormqr and dgemm once their
 * m n k passes OpenBLAS's threading threshold; docs/determinism.md). Each is
 * plain sequential C with a fixed order of operations, so its bits depend on
 * the input and the compiler only. Column-major with leading dimensions, as
 * the LAPACK routines they stand in for; the argument checks stay in linalg.c.
 */
#ifndef SUBSFM_KERNELS_H
#define SUBSFM_KERNELS_H

#include "core.h"

/* C := alpha op(A) op(B) + beta C (dgemm's contract; beta = 0 ignores C). */
SF_INTERNAL void sf_kernel_gemm(int transa, int transb, int m, int n, int k, double alpha,
                                const double *a, int lda, const double *b, int ldb, double beta,
                                double *c, int ldc);

/* Lower triangle of C := alpha op(A) op(A)^T + beta C, op(A) n x k (dsyrk 'L'). */
SF_INTERNAL void sf_kernel_syrk_lower(int trans, int n, int k, double alpha, const double *a,
                                      int lda, double beta, double *c, int ldc);

/* y[j] := sum_p a[p + j lda] t[p] over p = 0..k-1 in increasing order, for
 * j < q: y = A^T t with each entry the bits of sf_dot(column j, t, k), four
 * columns per pass over t (four independent sums instead of one chain). */
SF_INTERNAL void sf_kernel_dots(double *y, int q, int k, const double *a, size_t lda, const double *t);

/* t[p] := t[p] + a[p] y[0] + a[p + lda] y[1] + ... for p < k, each term added
 * in increasing j (the bits of q column updates t += a_j y_j one after
 * another), four columns per pass over t. */
SF_INTERNAL void sf_kernel_add_columns(double *t, int k, int q, const double *a, size_t lda, const double *y);

/* Eigenvalues w[n] ascending of the symmetric n x n matrix a (upper triangle
 * read), eigenvectors over a (column j for w[j]) when want_vectors:
 * Householder tridiagonalisation and the implicit QL iteration (EISPACK
 * tred2 / tql2). work holds n doubles. Returns 0 when a is not finite or the
 * QL iteration does not settle (30 n steps), 1 on success. */
SF_INTERNAL int sf_kernel_sym_eig(int want_vectors, int n, double *a, int lda, double *w,
                                  double *work);

/* The `count` largest eigenvalues w[count] ascending of the symmetric n x n
 * matrix a (upper triangle read; a is overwritten) and unit eigenvectors of
 * the nvec largest (nvec <= count) in the last nvec columns of z (ldz >= n;
 * column j for w[j], the other columns untouched): tridiagonalisation,
 * bisection, inverse iteration and the reflectors applied to nvec vectors
 * (kernel_eig.c). work holds 8 n doubles. Returns 0 when a is not finite. */
SF_INTERNAL int sf_kernel_sym_eig_top(int n, int count, int nvec, double *a, int lda, double *w, double *z,
                                      int ldz, double *work);

/* Householder QR of the m x n matrix a, m >= n, stored as dgeqrf stores it
 * (R on and above the diagonal, v with v_1 = 1 implied below it, tau[n]). */
SF_INTERNAL void sf_kernel_qr(int m, int n, double *a, int lda, double *tau);

/* C := op(Q) C (left) or C op(Q) (right), Q = H(1)...H(k) from sf_kernel_qr
 * (dormqr's contract, no workspace). */
SF_INTERNAL void sf_kernel_qr_apply(int left, int trans, int m, int n, int k, const double *a,
                                    int lda, const double *tau, double *c, int ldc);

/* Doubles of work sf_kernel_svd needs for an m x n matrix (SIZE_MAX when
 * that does not fit in size_t). */
SF_INTERNAL size_t sf_kernel_svd_lwork(int m, int n);

/* Thin SVD A = U diag(s) V^T of the m x n matrix a (destroyed): s[min(m,n)]
 * descending; u (m x min(m,n), ldu) when want_u, vt (min(m,n) x n, ldvt) when
 * want_vt; each may be NULL otherwise. Householder QR of the taller side,
 * then one-sided Jacobi (Hestenes) on the transposed triangular factor R^T
 * (Drmac and Veselic's preconditioning): its columns are rotated pairwise until
 * every pair is orthogonal to
 * sqrt(n) eps of their norms. Returns 0 when a is not finite or the sweeps do
 * not settle (60), 1 on success. */
SF_INTERNAL int sf_kernel_svd(int want_u, int want_vt, int m, int n, double *a, int lda, double *s,
                              double *u, int ldu, double *vt, int ldvt, double *work);

#endif /* SUBSFM_KERNELS_H */
