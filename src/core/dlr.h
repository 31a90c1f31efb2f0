/*
 * dlr.h - the smallest eigenpair of a diagonal-minus-low-rank matrix, and
 * Anderson acceleration of a fixed-point iteration: two methods that more than
 * one solver needs (smallbase's depth steps and projective's depth update;
 * smallbase's outer iteration and projective's depth iteration). Internal.
 */
#ifndef SUBSFM_CORE_DLR_H
#define SUBSFM_CORE_DLR_H

#include "core/core.h"

/* ---- Diagonal minus low rank: G = diag(d) - J J^T (core/dlr.c) -------------
 * n x n with d (n) and J (n x c, c small), never formed. J is given as
 * Y = diag(r) J (n x c, column-major, ld n) with a row scale r (n; NULL: 1):
 * what an inverse iteration by Woodbury holds (r_p = (d_p + s)^-1/2). A row
 * with r_p <= 0 is left out (z_p = 0): a point its data do not observe.
 * `lower`: a known lower bound of the smallest eigenvalue (-HUGE_VAL: none;
 * 0 when G is known to be positive semi-definite), `tolerance`: the root is
 * accepted when |m(lambda)| <= tolerance (the rounding level of the c x c
 * matrix below; 1e-14 for entries of order 1). */
typedef struct sf_dlr_matrix {
    int n, c;
    const double *d;      /* [n] */
    const double *Y;      /* [n x c], ld n: diag(r) J */
    const double *r;      /* [n] row scale, or NULL */
    double lower;
    double tolerance;
} sf_dlr_matrix;

/* Scratch of sf_dlr_smallest_eigpair for c columns: M (c x c), ev (c) and
 * LAPACK work (carved by sf_dlr_scratch_layout; the same call sizes and carves). */
typedef struct sf_dlr_scratch {
    double *M, *ev, *work;
    size_t lwork;
} sf_dlr_scratch;
SF_INTERNAL subsfm_status sf_dlr_scratch_layout(sf_arena *a, sf_dlr_scratch *s, int c);

/* The smallest eigenpair of G by its secular equation: for lambda below
 * min d (over the rows kept), G z = lambda z has z = (D - lambda)^-1 J v with
 * M(lambda) v = 0, M(lambda) = I - J^T (D - lambda)^-1 J (c x c). The smallest
 * eigenvalue m(lambda) of M decreases (m' = -|z|^2 for the unit eigenvector
 * v) and is concave, so it has one root below min d: the smallest eigenvalue
 * of G (by interlacing at most min d). Newton steps from lambda = max(0,
 * lower) (from the left they overshoot, from the right they converge
 * monotonically) kept inside a bisection bracket [lower, min d); noise-free
 * data put the root at 0 at once. Outputs: z (n, unnormalised; 0 on the rows
 * left out) and *lambda (may be NULL). SUBSFM_ERR_DEGENERATE when no row is
 * kept or z vanishes; SUBSFM_ERR_LAPACK. Cost O(n c^2 + c^3) per Newton step,
 * at most 100 steps. */
SF_INTERNAL subsfm_status sf_dlr_smallest_eigpair(double *z, double *lambda, const sf_dlr_matrix *g,
                                                  const sf_dlr_scratch *s);

/* ---- Anderson acceleration (core/anderson.c) -------------------------------
 * Of a fixed-point map x -> G(x) in R^dim (type II, Walker and Ni 2011): with
 * f_j = G(x_j) - x_j over the last depth + 1 pairs, the next iterate is
 * G(x_k) - sum_a gamma_a (G_{k-a} - G_{k-a-1}) with gamma minimising
 * |f_k - sum_a gamma_a (f_{k-a} - f_{k-a-1})| (column a = 0 the newest
 * difference). A fixed point of G is one of the accelerated iteration. The
 * history holds (f_j, G_j) in a ring of depth + 1 slots. The small problem
 * is solved by
 *   SF_ANDERSON_NORMAL   its normal equations (depth x depth) by Gaussian
 *                        elimination with partial pivoting (declines when a
 *                        pivot falls below 1e-12 of the largest diagonal):
 *                        O(dim depth^2), no LAPACK (depth <= SF_ANDERSON_MAX_DEPTH);
 *   SF_ANDERSON_LSTSQ    the dim x depth least squares by Householder QR
 *                        (sf_lstsq; declines on a rank-deficient history):
 *                        better conditioned, O(dim depth^2) plus a copy. */
#define SF_ANDERSON_MAX_DEPTH 8
enum { SF_ANDERSON_NORMAL = 0, SF_ANDERSON_LSTSQ = 1 };

typedef struct sf_anderson {
    int depth, solver;
    size_t dim;
    int count;            /* pairs held, 0 .. depth + 1 */
    int newest;           /* ring slot of the newest pair */
    double *f, *g;        /* (depth + 1) x dim each */
    double *A, *rhs;      /* LSTSQ: dim x depth and dim */
    double *work;         /* LSTSQ: sf_lstsq work */
    size_t lwork;
    /* NORMAL: the inner products of the differences, kept between mixes.
     * A difference is named by the ring slot of its newer pair; M[s + L t]
     * (L = SF_ANDERSON_MAX_DEPTH + 1) holds diff(s) . diff(t) while both
     * known[s] and known[t] are set (a push clears the two differences its
     * slot takes part in), so a mix computes only the newest difference's
     * products: depth + 1 passes over dim instead of depth (depth + 3) / 2. */
    double M[(SF_ANDERSON_MAX_DEPTH + 1) * (SF_ANDERSON_MAX_DEPTH + 1)];
    unsigned char known[SF_ANDERSON_MAX_DEPTH + 1];
} sf_anderson;

/* Carves the history (and the least-squares scratch) from the arena; the
 * same call sizes and carves. The history starts empty. */
SF_INTERNAL subsfm_status sf_anderson_layout(sf_arena *a, sf_anderson *an, int depth, size_t dim,
                                             int solver);
/* Forgets every pair (the next mix declines until two pairs are held). */
SF_INTERNAL void sf_anderson_reset(sf_anderson *an);
/* Records the pair (x, G(x)), dropping the oldest when depth + 1 are held. */
SF_INTERNAL void sf_anderson_push(sf_anderson *an, const double *x, const double *gx);
/* The newest G(x) held (dim), or NULL when empty. */
SF_INTERNAL const double *sf_anderson_newest_g(const sf_anderson *an);
/* out (dim) := the accelerated iterate from the pairs held. Returns 1, or 0
 * when it declines (fewer than two pairs, a singular or non-finite fit, a
 * non-finite result): out is then unspecified. */
SF_INTERNAL int sf_anderson_mix(double *out, sf_anderson *an);

#endif /* SUBSFM_CORE_DLR_H */
