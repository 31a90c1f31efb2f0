/*
 * sb_internal.h - the numerical steps of the small-baseline solvers (paper 000,
 * section 2), shared by the general and linear solvers (sb_*.c) and by the
 * planar methods (planar*.c). Nothing here is exported.
 *
 * Notation (paper 000; a column-major matrix "m x n" has leading dimension m):
 *   np points, nf frames, n = nf - 1 displacement columns (frames 1..nf-1).
 *   xs[np], ys[np]   frame-0 image coordinates x_p, y_p.
 *   zeta[np]         inverse depths {Z^-1}.
 *   2np-vectors      stack the x components (rows 0..np-1) over the y
 *                    components (rows np..2np-1), as Phi, Psi and D do.
 *   Phi(zeta)        2np x 3: [-{zeta} 0 {x zeta}; 0 -{zeta} {y zeta}]  (2)
 *   Psi              2np x 3: rotational flows [-{xy} {1+x^2} -{y}; -{1+y^2} {xy} {x}]
 *   B(t)             2np x np with Phi(zeta) t = B(t) zeta:
 *                    [diag(t_z x - t_x); diag(t_z y - t_y)]. In the paper's
 *                    section 3.1 notation H B(t) = H_t = -t_x H_x - t_y H_y + t_z H_z.
 *   H                (2np-3) x 2np with H Psi = 0 and H H^T = I: the last 2np-3
 *                    rows of Q^T for the Householder QR Psi = Q [R; 0]. It is
 *                    never formed: sf_sb_apply_h / sf_sb_apply_ht apply it with
 *                    the reflectors (DESIGN.md "Scale").
 *   P         = H^T H = I - Q1 Q1^T, Q1 (2np x 3) the first three columns of Q.
 *                    Every least-squares problem "H (...)" of the paper is
 *                    solved here as "P (...)" in 2np-space: ||H v|| = ||P v||,
 *                    and the left singular vectors of P D W are H^T times those
 *                    of H D W (same singular values, same right vectors).
 *   W         = (I + 1 1^T)^(-1/2), n x n: the column whitening. Every column
 *                    of D carries the same frame-0 noise, so the noise of a row
 *                    of D has covariance sigma^2 (I + 1 1^T); D W has white rows.
 *                    The translations are then found as Tw = T W and T = Tw W^-1.
 *   A         = P D W (2np x n): the whitened, de-rotated displacement matrix.
 *   Tw        3 x n: the whitened translations T W.
 *
 * What each function computes:
 *   sf_sb_rotation_step          R^i from (1) given T^i and zeta (T = 0 start): the
 *                                rotation that best aligns x_p - T^i zeta_p with x_p^i
 *                                (orthogonal Procrustes on unit rays; exact without
 *                                noise when T and zeta are exact; always proper).
 *                                sf_sb_rotation_step_weighted: the same with fixed
 *                                per-point weights (what the driver uses).
 *   sf_sb_displacement_matrix    D (2np x n): warped frame-i points minus frame-0 points.
 *   sf_sb_correct_displacements  D := D (1 - T_z^i zeta_p): the correction of the
 *                                small-baseline approximation (2) (papers/README.md).
 *   sf_sb_whiten_columns         M := M W or M W^-1 (rows of M of length n).
 *   sf_sb_rotational_flow        Psi.
 *   sf_sb_annihilator_factor     the Householder QR of Psi and Q1.
 *   sf_sb_project_rotation_out   V := P V for 2np x k V (O(np k)).
 *   sf_sb_apply_h, sf_sb_apply_ht  H V (2np -> 2np-3 rows) and H^T V (back).
 *   sf_sb_factor_displacements   SVD of A: left vectors (2np-space), s, V^T (for n <= 12
 *                                frames from the eigenvectors of A^T A, which resolves
 *                                singular values down to ~1e-8 s1; dgesvd otherwise).
 *   sf_sb_inverse_depths_general Algorithm 1 step 3a: zeta from P Phi(zeta) in span(S).
 *   sf_sb_flow_translation_direction  the translation direction of one flow field
 *                                (a left singular vector) from the continuous
 *                                epipolar constraint: linear, 9 unknowns, np >= 8.
 *   sf_sb_inverse_depths_given_directions  zeta (and the scales c_j) from
 *                                P B(t_j) zeta = c_j u_j for k known directions t_j.
 *   sf_sb_fit_translations       Tw minimising ||A - P Phi(zeta) Tw|| for fixed zeta.
 *   sf_sb_cost                   ||A - P Phi(zeta) Tw||_F^2, the residual of (4).
 *   sf_sb_refit                  safeguarded Gauss-Newton (Levenberg-Marquardt) steps on
 *                                that cost over zeta and Tw (free, and Tw = V M with a rank-1
 *                                basis V: structured, O(np) per step, no np x np matrix;
 *                                rank-r bases r >= 2 (planar): dense normal equations).
 *   sf_sb_normalise_scale        the internal gauge: mean(zeta) = 1.
 *   sf_sb_change                 the convergence measure between two iterates.
 *   sf_sb_reprojection_rms       RMS image residual of (R, T, zeta) under model (1).
 *
 * Statuses: SUBSFM_OK or the status of the failing LAPACK call; the steps that
 * can meet a degenerate configuration say so below.
 */
#ifndef SUBSFM_SB_INTERNAL_H
#define SUBSFM_SB_INTERNAL_H

#include "core/core.h"
#include "core/linalg.h"
#include <float.h>

/* The first published layouts (0.1.0) of subsfm_sb_options (it ends with
 * seed) and subsfm_sb_report (it ends with noise_level): callers built against
 * them get the defaults of the fields appended since, and a caller's
 * struct_size must lie between these and the current sizes. */
#define SF_SB_OPTIONS_FIRST_SIZE (offsetof(subsfm_sb_options, seed) + sizeof(uint64_t))
#define SF_SB_REPORT_FIRST_SIZE (offsetof(subsfm_sb_report, noise_level) + sizeof(double))

/* ---- Rotation step ---------------------------------------------------------- */

/* R (row-major 3x3) from (1) for frame `frame` of x[nf][np][2]: maximises
 * sum_p u_p^T R a_p over rotations, with a_p = (x_p, y_p, 1) - T zeta_p and
 * u_p = (x_p^i, y_p^i, 1), both normalised. T (3) may be NULL (T = 0; zeta is
 * then unused and may be NULL). SUBSFM_ERR_DEGENERATE if the rays do not fix a
 * rotation (fewer than two independent directions). Cost O(np). */
SF_INTERNAL subsfm_status sf_sb_rotation_step(double R[9], const double *x, int np, int frame,
                                              const double *T, const double *zeta);

/* The same maximising sum_p w_p u_p^T R a_p with the caller's weights w[np]
 * and u_p, a_p not normalised (the driver uses w_p = 1/(|u_p| |x_p|), fixed
 * for a solve: no square roots per iteration). Exact on exact data. R_start
 * (may be NULL): a nearby rotation (the previous iterate's) to start the
 * maximisation from (sf_sb_polar_rotation_from). */
SF_INTERNAL subsfm_status sf_sb_rotation_step_weighted(double R[9], const double *x, int np,
                                                       int frame, const double *T,
                                                       const double *zeta, const double *w,
                                                       const double *R_start);

/* The same rotation as sf_sb_polar_rotation (the maximiser of tr(R^T M)),
 * by Newton steps on SO(3) from the nearby rotation R0; R may alias R0. */
SF_INTERNAL subsfm_status sf_sb_polar_rotation_from(double R[9], const double M[9],
                                                    const double R0[9]);

/* The rotation nearest to M (polar factor by scaled Newton iteration, falling
 * back to the SVD when M is far from a rotation). */
SF_INTERNAL subsfm_status sf_sb_polar_rotation(double R[9], const double M[9]);

/* ---- Displacements ------------------------------------------------------------ */

/* D (2np x n, column-major, ld 2np) from x[nf][np][2] and R[nf][3][3]: column
 * i-1 holds d_p^i = [I 0](R^iT x_p^i / (R^iT x_p^i)_z - x_p) (section 2).
 * SUBSFM_ERR_NO_CONVERGENCE if a warped point falls at or behind infinity
 * (a rotation estimate turned a ray by 90 degrees or more). */
SF_INTERNAL subsfm_status sf_sb_displacement_matrix(double *D, const double *x, int np, int nf,
                                                    const double *R);

/* D := D (1 - T_z^i zeta_p) entrywise: exact perspective gives
 * d_p^i (1 - T_z^i zeta_p) = Phi(zeta) T^i for exact rotations (papers/README.md,
 * footnote 1). T is 3 x n column-major (T^1..T^n). */
SF_INTERNAL void sf_sb_correct_displacements(double *D, int np, int n, const double *T,
                                             const double *zeta);

/* M := M W (inverse = 0) or M W^-1 (inverse = 1) for a rows x n column-major
 * matrix M with leading dimension ld; W = (I + 1 1^T)^(-1/2) (n x n) has the
 * closed form I + a 1 1^T with a = (1/sqrt(n+1) - 1)/n, and W^-1 = I + b 1 1^T
 * with b = (sqrt(n+1) - 1)/n. Cost O(rows n). */
SF_INTERNAL void sf_sb_whiten_columns(double *M, int rows, int n, int ld, int inverse);

/* ---- The annihilator H of the rotational flows (3) ------------------------------ */

/* Psi (2np x 3, ld 2np). */
SF_INTERNAL void sf_sb_rotational_flow(double *psi, const double *xs, const double *ys, int np);

/* Householder QR of Psi: qr (2np x 3) and qtau[3] for sf_sb_apply_h, and Q1
 * (2np x 3), the orthonormal basis of range(Psi). work[lwork] from
 * sf_sb_annihilator_lwork. */
SF_INTERNAL subsfm_status sf_sb_annihilator_lwork(int np, size_t *lwork);
SF_INTERNAL subsfm_status sf_sb_annihilator_factor(double *qr, double qtau[3], double *q1,
                                                   const double *xs, const double *ys, int np,
                                                   double *work, size_t lwork);

/* V := (I - Q1 Q1^T) V for the 2np x k matrix V (ld 2np). Cost O(np k). */
SF_INTERNAL void sf_sb_project_rotation_out(double *V, int k, const double *q1, int np);

/* out ((2np-3) x k, ld 2np-3) := H in (2np x k, ld 2np); scratch: 2np k doubles
 * plus the lwork of sf_sb_apply_h_lwork. */
SF_INTERNAL subsfm_status sf_sb_apply_h_lwork(int np, int k, size_t *lwork);
SF_INTERNAL subsfm_status sf_sb_apply_h(double *out, const double *in, int k, const double *qr,
                                        const double qtau[3], int np, double *scratch,
                                        double *work, size_t lwork);
/* out (2np x k) := H^T in ((2np-3) x k); the same lwork as sf_sb_apply_h. */
SF_INTERNAL subsfm_status sf_sb_apply_ht(double *out, const double *in, int k, const double *qr,
                                         const double qtau[3], int np, double *work, size_t lwork);
/* ---- Factorization of HD (4) ------------------------------------------------------ */

/* SVD of A (2np x n): S (2np x n, the left singular vectors, already in
 * 2np-space), s[n] descending (s[j] = 0 for j >= n), Vt (n x n). `a` (2np x n)
 * is copied into `scratch` (2np n doubles) first, so A is kept. */
SF_INTERNAL subsfm_status sf_sb_factor_lwork(int np, int n, size_t *lwork);
SF_INTERNAL subsfm_status sf_sb_factor_displacements(double *S, double *s, double *Vt,
                                                     const double *A, int np, int n,
                                                     double *scratch, double *work, size_t lwork);

/* D_p = sum_k |B(t_k) row p|^2 (the parallax energy of point p) at or below
 * this fraction of max D: the point sits at the focus of expansion of every
 * direction to the rounding of the computation, and its coordinate of zeta is
 * not observed (the depth steps and the refit leave it out; it gets the mean).
 * The bound: the depth matrix G = D - J J^T satisfies 0 <= G <= D, so
 * ||G|| <= max D, and the zero eigenvalue of noise-free data is computed to
 * within a few eps ||G|| per accumulated term (the Woodbury apply sums at most
 * 18 columns, the refit's Gram matrix 20); e_p's Rayleigh quotient G_pp <= D_p
 * is then inside that rounding and the smallest eigenvector's component on p
 * is decided by rounding, not by the data. 64 eps (1.4e-14) covers the terms
 * with a margin. Measured (test_smallbase_linear, the point at the focus,
 * noise-free): with the former bound 1e-28 the eigenvector turned onto e_p
 * once D_p fell to 4e-17 max D (i386, x87) or 5e-18 (x86-64), and the point's
 * depth was whatever the rounding gave (on i386 behind a camera); at 1e-13 -
 * 2e-16 max D the component is still the data's. */
#define SB_UNOBSERVED (64.0 * DBL_EPSILON)

/* ---- Translation and depth ----------------------------------------------------------- */

/* Scratch of the depth steps below (diagonal-minus-low-rank eigen-problems,
 * never formed): O(np) doubles, 21 np + a few hundred. */
SF_INTERNAL subsfm_status sf_sb_depth_scratch(int np, int k, size_t *doubles);

/* Algorithm 1 step 3a: zeta (unit norm, sum > 0) minimising
 * sum_{w=x,y,z} ||(P - S S^T) E_w zeta||^2 with E_x = [I; 0], E_y = [0; I],
 * E_z = [diag x; diag y]; i.e. H Phi(zeta) = S U solved for zeta and U (U
 * eliminated: U = S^T Phi(zeta)). S is the 2np x 3 leading block of the left
 * singular vectors (ld 2np). The smallest eigenvector of the np x np matrix
 * G = D - J J^T (diagonal minus rank 18), never formed: inverse iteration by
 * Woodbury (an 18 x 18 capacitance matrix), the secular equation
 * (sf_dlr_smallest_eigpair, core/dlr.h) when it does not settle. A point with D_p = 0 to
 * rounding (D_p <= 1e-28 max D: at the focus of expansion of every direction)
 * is not observed by G: it is left out and gets the mean of the others.
 * O(np) time and memory. scratch: sf_sb_depth_scratch(np, 3). */
SF_INTERNAL subsfm_status sf_sb_inverse_depths_general(double *zeta, const double *S,
                                                       const double *q1, const double *xs,
                                                       const double *ys, int np,
                                                       double *scratch, size_t scratch_doubles);

/* The same, with the inverse iteration started from `start` (np; e.g. the
 * previous iterate; NULL: the constant vector). */
SF_INTERNAL subsfm_status sf_sb_inverse_depths_general_from(double *zeta, const double *start,
                                                            const double *S, const double *q1,
                                                            const double *xs, const double *ys,
                                                            int np, double *scratch,
                                                            size_t scratch_doubles);

/* The direction t (unit 3-vector; sign arbitrary) of the translation of the
 * flow field g (2np, the rotation part arbitrary): for each point
 * t^T (x_p x g_p) = x_p^T s x_p with s symmetric (the continuous epipolar
 * constraint); t and s from the smallest right singular vector of the np x 9
 * system. np >= 9 for a unique answer... np >= 8 suffices generically.
 * scratch: sf_sb_direction_scratch doubles. */
SF_INTERNAL subsfm_status sf_sb_direction_scratch(int np, size_t *doubles);
SF_INTERNAL subsfm_status sf_sb_flow_translation_direction(double t[3], const double *g,
                                                           const double *xs, const double *ys,
                                                           int np, double *scratch,
                                                           size_t scratch_doubles);

/* The refinement of the linear-motion algorithm [7] (paper 000 section 4, item 1:
 * "it refines the estimates of the translation directions by minimizing
 * appropriate error functions"): t (unit, in/out; from
 * sf_sb_flow_translation_direction) minimising the error of the flow field g
 * (2np) with depths and rotation free: per point the component of
 * g_p - (Q1 w)_p normal to b_p(t) = (t_z x_p - t_x, t_z y_p - t_y), w the best
 * rotation (the subspace residual of [3] with the depths eliminated per
 * point). Levenberg-Marquardt on the 2 tangent coordinates of the sphere
 * (forward differences); a step is kept only when it lowers the error.
 * scratch: 7 np doubles. O(np) per iteration, at most 30 iterations. */
SF_INTERNAL subsfm_status sf_sb_refine_flow_direction(double t[3], const double *g, const double *q1,
                                                      const double *xs, const double *ys, int np,
                                                      double *scratch, size_t scratch_doubles);

/* zeta (unit, sum > 0) and c[k] from P B(t_j) zeta = c_j u_j, j = 1..k, for the
 * directions t (3 x k, column-major) and the unit vectors u_j = S(:, j)
 * (2np-space, ld 2np): the smallest eigenvector of
 * sum_j B(t_j)^T (P - u_j u_j^T) B(t_j). This is the depth step of the linear
 * motion algorithm ([7], paper 000 section 4 item 1). c may be NULL. The
 * same structured solve as sf_sb_inverse_depths_general (J has 4 k columns);
 * a point at the focus of expansion of every t_j is left out and gets the
 * mean of the others. scratch: sf_sb_depth_scratch(np, 4). */
SF_INTERNAL subsfm_status sf_sb_inverse_depths_given_directions(double *zeta, double *c,
                                                                const double *t, int k,
                                                                const double *S,
                                                                const double *q1,
                                                                const double *xs,
                                                                const double *ys, int np,
                                                                double *scratch,
                                                                size_t scratch_doubles);

/* Tw (3 x n) minimising ||A - P Phi(zeta) Tw||_F for fixed zeta (3x3 normal
 * equations). scratch: 6 np doubles. SUBSFM_ERR_RANK_DEFICIENT if P Phi(zeta)
 * has rank < 3. */
SF_INTERNAL subsfm_status sf_sb_fit_translations(double *Tw, const double *zeta, const double *A,
                                                 const double *q1, const double *xs,
                                                 const double *ys, int np, int n,
                                                 double *scratch);

/* ||A - P Phi(zeta) Tw||_F^2. scratch: 2np doubles. */
SF_INTERNAL double sf_sb_cost(const double *zeta, const double *Tw, const double *A,
                              const double *q1, const double *xs, const double *ys, int np,
                              int n, double *scratch);

/* Parametrisations of Tw for sf_sb_refit. */
enum {
    SF_SB_REFIT_FREE = 0,    /* Tw unconstrained (3 x n): general motion */
    SF_SB_REFIT_BASIS = 1    /* Tw = V M, V 3 x r and M r x n both unknown (r = 1: linear) */
};

/* Up to `steps` safeguarded Gauss-Newton steps on sf_sb_cost over zeta and
 * the parameters of Tw: a step is kept only when it lowers the cost (else the
 * Levenberg-Marquardt damping grows and the step is retried, up to 6 times).
 * The gauge (zeta, Tw) -> (c zeta, Tw / c), and for BASIS the GL(r) freedom of
 * (V, M), are removed by penalties on the components of the step along them.
 * mode FREE: V unused (NULL), M = Tw (3 x n). mode BASIS: V (3 x r), M (r x n),
 * Tw = V M on return. zeta, V, M are updated in place; Tw (3 x n) receives the
 * translations. *cost receives the final cost. scratch: sf_sb_refit_scratch.
 * FREE and BASIS with r = 1 take the structured step of sb_refit_structured.c (the
 * zeta block diagonal minus rank 9 plus the gauge, eliminated by Woodbury and
 * Sherman-Morrison): cost per step O(np (n + 400) + n^3) (FREE: O(np (n + 400))),
 * memory O(np). BASIS with r >= 2: the dense normal equations, O(n np q + q^3),
 * q = np + 3r + r n parameters. */
SF_INTERNAL subsfm_status sf_sb_refit_scratch(int np, int n, int mode, int r, size_t *doubles);
SF_INTERNAL subsfm_status sf_sb_refit(double *zeta, double *V, double *M, double *Tw, double *cost,
                                      int mode, int r, int steps, const double *A,
                                      const double *q1, const double *xs, const double *ys,
                                      int np, int n, double *scratch, size_t scratch_doubles);

/* The inverse depths below which a point is "far" (linear motion, the
 * driver's final check): SF_SB_FAR_RATIO times their mean. A point at the
 * focus of expansion has no parallax, so noise alone decides the sign of its
 * unconstrained inverse depth; bounded, the least-squares answer is the floor
 * (a point about 1000 times farther than the mean inverse depth says) and the
 * cost tells whether the data allow it (sb_solve.c, far_points_check). */
#define SF_SB_FAR_RATIO 1e-3

/* sf_sb_refit in BASIS mode over zeta >= floor, floor = floor_ratio (in (0, 1))
 * times mean(zeta) at the start: projected Gauss-Newton. The start and every
 * step's result are projected onto the bound (the structured rank-1 step is
 * kept as it is: no active set), and the safeguard (the cost must fall) is
 * unchanged. Same scratch as sf_sb_refit. */
SF_INTERNAL subsfm_status sf_sb_refit_floor(double *zeta, double *V, double *M, double *Tw, double *cost,
                                            int r, int steps, double floor_ratio, const double *A,
                                            const double *q1, const double *xs, const double *ys,
                                            int np, int n, double *scratch, size_t scratch_doubles);

/* zeta := zeta / mean(zeta), Tw := Tw * mean(zeta) (3 x n). SUBSFM_ERR_DEGENERATE
 * when mean(zeta) is not positive and finite. */
SF_INTERNAL subsfm_status sf_sb_normalise_scale(double *zeta, double *Tw, int np, int n);

/* max(largest rotation angle (rad) of R_a^i R_b^iT, |T_a - T_b| / |T_b|,
 * |zeta_a - zeta_b| / |zeta_b|). R[nf][9] row-major, T 3 x n, zeta np. */
SF_INTERNAL double sf_sb_change(const double *Ra, const double *Rb, const double *Ta,
                                const double *Tb, const double *za, const double *zb, int np,
                                int nf);

/* RMS over frames 1..nf-1 and points of the distance between x_p^i and the
 * projection of (x_p, 1/zeta_p) by (R^i, T^i) under (1), in normalised units.
 * Points projecting behind a camera count with a distance of 1e3. */
SF_INTERNAL double sf_sb_reprojection_rms(const double *x, int np, int nf, const double *R,
                                          const double *T, const double *zeta);

/* ---- The per-method translation/depth step ---------------------------------------
 * The driver (sb_iterate.c) runs steps 1-3 of Algorithm 1 and calls one method
 * function per iteration with this state. A method reads A, S, s, Vt (and
 * may use qr/q1/xs/ys with the functions above), and writes zeta (np, mean 1)
 * and Tw (3 x n, T W) - and for planar methods `normal`. On entry zeta/Tw
 * hold the previous iterate when have_estimate is 1 (a candidate start).
 * `persist` survives across iterations of one solve (zeroed at the start);
 * `scratch` does not. Return SUBSFM_OK or an error status (the solve stops
 * with it). */
typedef struct sf_sb_state {
    int np, nf, n;                  /* points, frames, n = nf - 1 columns */
    const double *x;                /* x[nf][np][2] (caller's input) */
    const double *xs, *ys;          /* frame-0 coordinates */
    const double *qr, *qtau, *q1;   /* Householder QR of Psi, and Q1 */
    const double *A;                /* P D W (2np x n) */
    const double *S, *s, *Vt;       /* SVD of A: S (2np x kmin), s (kmin), Vt (kmin x n) */
    int kmin;                       /* min(2np, n) */
    int rank;                       /* 3, 2 or 1: the rank of T for the motion type */
    int have_estimate;
    int iteration;                  /* 1-based */
    double *zeta;                   /* in/out [np] */
    double *Tw;                     /* in/out [3 n] */
    double normal[3];               /* out (planar): unit normal */
    const subsfm_sb_options *opts;  /* the adopted options (full current layout) */
    double *scratch;
    size_t scratch_doubles;
    double *persist;
    size_t persist_doubles;
    double last_change;             /* sf_sb_change of the previous iteration (HUGE_VAL at first) */
} sf_sb_state;

/* Converging - an estimate whose last change is below 1e-2 - with refit steps
 * on: a method's linear estimate then always loses the cost comparison to the
 * previous iterate (measured: the general step gave identical results; the
 * planar candidate lost 8560 of 8560 such comparisons on 20 x 8 scenes at tau
 * 0.1-0.2, 1 px), so the step only refits the previous iterate and the driver
 * skips the SVD the linear estimate would need. */
static inline int sf_sb_refit_only(const sf_sb_state *st)
{
    return st->have_estimate && st->last_change < 1e-2 && st->opts->refit_steps > 0;
}

/* Planar methods (planar_method.c, issue 4). scratch and persist sizes in doubles for
 * a method of SUBSFM_SB_METHOD_SINGLE_B .. _HYBRID with m = multiple_b_count
 * b's (linear in np: O(np m)), and the step itself. The
 * step may return SUBSFM_ERR_BAD_OPTION for a method it does not build.
 * The driver reserves the sizes of HYBRID (what AUTO uses for planar motion)
 * and of the method in the options. The step is called once per iteration with
 * st->rank = 2; it must write zeta (mean 1, sf_sb_normalise_scale), Tw and
 * normal. The planar tools: sf_sb_apply_h /
 * _ht, sf_sb_refit with SF_SB_REFIT_BASIS and r = 2 (V spans the plane:
 * normal = V1 x V2), sf_sb_fit_translations, sf_sb_cost. */
SF_INTERNAL subsfm_status sf_sb_planar_sizes(int method, int np, int nf, int m, size_t *scratch_doubles,
                                             size_t *persist_doubles);
SF_INTERNAL subsfm_status sf_sb_step_planar(int method, sf_sb_state *st);

#endif /* SUBSFM_SB_INTERNAL_H */
