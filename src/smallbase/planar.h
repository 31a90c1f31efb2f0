/*
 * planar.h - the planar-motion translation/depth steps of paper 000, section 3
 * (internal). Each step takes the rank-2 structure factor of HD and returns
 * the inverse depths, the plane normal and the 3x2 matrix A with T = A M^T.
 * sf_sb_planar_sizes() / sf_sb_step_planar() (sb_internal.h, planar_method.c)
 * wrap them for the driver of sb_solve.c. Files: planar_algebra.c (shared
 * algebra, workspace), planar_steps.c (the systems), planar_method.c (hook).
 *
 * Notation (derived once, checked numerically on noise-free data):
 *   z = {Z^-1};  Phi(z) v = B(v) z with B(v) (2np x np) diagonal per block:
 *   (B(v) z)_p = (v_z x_p - v_x) z_p, (B(v) z)_{np+p} = (v_z y_p - v_y) z_p;
 *   H Phi(z) v = H_v z with H_v = H B(v) = -v_x H_x - v_y H_y + v_z H_z.
 *   Missing equation (9): with V = [a1 + v1 b, a2 + v2 b],
 *       (H_a1 + v1 H_b) z = S U_1,   (H_a2 + v2 H_b) z = S U_2,
 *   under which the printed signs of (6)-(11) agree; b = Z, a1 = X, a2 = Y
 *   gives (7).
 *   N_b H (N_b annihilates the columns of H_b) is never formed: ||N_b H r|| is
 *   the norm of r projected off range([Psi B(b)]), computed per point (the
 *   columns of B(b) have disjoint supports) and then off 5 columns.
 *   H^T (I - P_S) H = I - W W^T with W = [Q1, S~] orthonormal (2np x 5), so
 *   the systems with V fixed, (13) and (15) are diagonal-minus-low-rank too:
 *   no step forms H.
 *   [b.(x, y, 1); 0; 0] is an exact null vector of G (8) for any data.
 *   Every homogeneous system is solved from its normal equations, each a
 *   diagonal minus low rank (planar_structured.h: no np x np matrix):
 *   sigma_max / sigma_2 of these projected systems was measured at about 2.5,
 *   so squaring the condition number costs nothing.
 *
 * Departure from the paper, everywhere: the nuisance unknowns U are
 * eliminated (variable projection: each block's residual is projected off
 * the columns that multiply U) instead of being kept in the homogeneous
 * unknown vector, and U is recovered afterwards by least squares. Noise-free
 * answers are identical; the unit-norm constraint then falls on {Z^-1} alone
 * (independent of how S is scaled), and the size of every system is np (3np
 * for (15)) whatever the number m of b's.
 *
 * Conventions: matrices column-major; S_full is H^T S (2np x 2), the structure
 * factor of HD mapped back to displacement space (left singular vectors times
 * singular values), so that the steps do not depend on the basis of H.
 */
#ifndef SUBSFM_SMALLBASE_PLANAR_H
#define SUBSFM_SMALLBASE_PLANAR_H

#include "core/core.h"
#include "smallbase/planar_structured.h"

typedef enum sf_planar_method {
    SF_PLANAR_SINGLE_B = 0,      /* one b: the best of X, Y, Z (smallest v1^2 + v2^2) */
    SF_PLANAR_MULTIPLE_B = 1,    /* Algorithm 2 */
    SF_PLANAR_INTERSECTION = 2,  /* Algorithm 3 */
    SF_PLANAR_HYBRID = 3,        /* section 3.3: depth from (10), normal and T from (13) */
    SF_PLANAR_KNOWN_NORMAL = 4   /* V fixed by a caller's normal: (5) solved for z and U */
} sf_planar_method;

/* Fewest points every planar step accepts: (15) has 2(2np-3) rows, of rank
 * at most 2(2np-5) after S is projected out, for 3np unknowns and a
 * one-dimensional null space: np >= 9. */
#define SF_PLANAR_MIN_POINTS 9
/* Most b's of the multiple-b system (the public option allows 16). */
#define SF_PLANAR_MAX_B 16

typedef struct sf_planar_params {
    int method;                  /* sf_planar_method */
    int m;                       /* number of b's (multiple b, hybrid), 1..SF_PLANAR_MAX_B */
    double alpha;                /* cone angle of the b's around the normal, radians */
    double known_normal[3];      /* SF_PLANAR_KNOWN_NORMAL: the normal (any length > 0) */
    int axis;                    /* SF_PLANAR_SINGLE_B: -1 the best of X, Y, Z by v1^2 + v2^2,
                                    0..2 that axis alone */
} sf_planar_params;

/* What a planar step carries from one iteration to the next. */
typedef struct sf_planar_state {
    double normal[3];            /* current unit normal, valid when have_normal */
    int have_normal;
    int initialised;             /* set by sf_planar_state_init */
    sf_rng rng;                  /* draws of the cone of b's */
    double phase;                /* azimuth of the first b, drawn once */
    int have_phase;
    int single_axis;             /* SINGLE_B: 1 + the axis picked at the first estimate, 0 none */
} sf_planar_state;

/* Workspace slices of one planar step (filled by sf_planar_layout): O(np m)
 * doubles, no np x np matrix (planar_structured.h). */
typedef struct sf_planar_ws {
    int np, kmax;
    size_t lwork;
    const double *xs, *ys;       /* frame-0 coordinates (set by sf_planar_solve_system) */
    const double *qr, *qtau;     /* Householder QR of Psi (set by sf_planar_solve_system) */
    double *s_full;              /* copy of S_full (2np x 2) */
    double *s_h;                 /* Q_psi^T S_full (2np x 2): rows 3.. are S in H coordinates */
    double *qs;                  /* orthonormal basis of S in H coordinates ((2np-3) x 2) */
    double *bbuf;                /* 12 np: the pieces of one b's blocks */
    double *rot;                 /* 2np: the per-point rotations of (15) */
    double *vecs;                /* 2np x 12 scratch vectors */
    double *sol;                 /* kmax + 3: the null vector of the last system */
    double *ls_a, *ls_b;         /* 2(2np-3) x 3 least squares and its right-hand side */
    double *zkeep;               /* np: depths kept aside between sub-steps */
    double *zeta1;               /* np: the extra null vector b.(x, y, 1) of single b */
    double *w5;                  /* 2np x 5: orthonormal [Q1, S~], H^T (I - P_S) H = I - W W^T */
    double *work;                /* LAPACK scratch, lwork doubles */
    sf_planar_frame frame;       /* np, xs, ys, w5 for the systems (set by sf_planar_solve_system) */
    int structure_ready;         /* s_full, s_h, qs, w5 hold the structure of qr, qtau and s_full
                                  * (sf_planar_solve_system; sf_planar_layout clears it) */
    sf_dlr sys;                  /* the system being solved (planar_structured.h) */
    sf_dlr_solver solve;         /* its solver: sf_dlr_smallest (the tests put a dense reference) */
} sf_planar_ws;

/* Columns of ws->vecs: single b uses 12 (hv 0-5, q3 6-8, its source 9-11). */
#define SF_PLANAR_VEC_COLS 12
#define SF_PLANAR_TWO_PI 6.283185307179586476925286766559

/* ---- the shared algebra (planar_algebra.c) ----------------------------------- */

/* An orthonormal basis a1, a2, b of R^3 with b along bin (bin != 0). */
SF_INTERNAL void sf_planar_basis_around(double a1[3], double a2[3], double b[3], const double bin[3]);
/* out = B(v) z (2np): the translational flow of v for inverse depths z, (2). */
SF_INTERNAL void sf_planar_flow_vector(double *out, const double v[3], const double *z,
                                       const sf_planar_ws *ws);
/* c (2np x ncols, ld 2np) := Q_psi^T c: rows 3.. are then H c (H Psi = 0). */
SF_INTERNAL subsfm_status sf_planar_apply_h(sf_planar_ws *ws, double *c, int ncols);
/* q (rows x ncols, ld ldq) := an orthonormal basis of the columns of src
 * (ld lds), by Gram-Schmidt applied twice; SUBSFM_ERR_DEGENERATE at rank < ncols. */
SF_INTERNAL subsfm_status sf_planar_orthonormal_columns(double *q, int ldq, const double *src, int lds,
                                                        int rows, int ncols);
/* x := x - Q Q^T x for the rows-vector x and the orthonormal rows x nq Q. */
SF_INTERNAL void sf_planar_project_off(double *x, const double *q, int ldq, int nq, int rows);
/* Unit eigenvector of the largest eigenvalue of the symmetric 3x3 g (destroyed). */
SF_INTERNAL subsfm_status sf_planar_top_eigenvector3(double out[3], double g[9], sf_planar_ws *ws);
/* Leading left singular vector of the n x 3 matrix y (ld ld). */
SF_INTERNAL subsfm_status sf_planar_leading_left_vector(double *out, const double *y, int n, int ld,
                                                        sf_planar_ws *ws);
/* z := -z when sum(z) < 0 (depths positive); SUBSFM_ERR_DEGENERATE when the sum is 0. */
SF_INTERNAL subsfm_status sf_planar_make_depths_positive(double *z, int np);

/* The null vector of the system in ws->sys (planar_structured.h: every
 * system (8)-(15) is a diagonal minus low rank) into ws->sol. */
SF_INTERNAL subsfm_status sf_planar_system_null_vector(sf_planar_ws *ws);

/* A = V U^-1 with U from (5) given z: T = V U^-1 M^T. */
SF_INTERNAL subsfm_status sf_planar_translations_for_basis(double A[6], const double V[6],
                                                           const double *z, sf_planar_ws *ws);
/* The same for the plane with this normal (V spans the plane). */
SF_INTERNAL subsfm_status sf_planar_translations_for_normal(double A[6], const double *z,
                                                            const double normal[3], sf_planar_ws *ws);
/* The sign rule of the output normal: unit, its largest-magnitude component positive. */
SF_INTERNAL void sf_planar_orient_normal(double n[3]);

/* Reserves every slice a step of this method needs for np points and m b's
 * (the columns of (10) grow with m: 10 m). */
SF_INTERNAL void sf_planar_layout(sf_arena *a, int np, int method, int m, sf_planar_ws *ws);

SF_INTERNAL void sf_planar_state_init(sf_planar_state *st, uint64_t seed);

/* One translation/depth step for planar motion.
 *   z[np]      out: inverse depths, unit norm, sum(z) > 0
 *   A[6]       out: 3x2 column-major, T = A M^T with M the right factor of HD
 *   normal[3]  out: unit plane normal, its largest-magnitude component positive
 *   xs, ys     frame-0 normalised coordinates [np]
 *   qr, qtau   Householder QR of Psi (sf_sb_annihilator_factor)
 *   S_full     2np x 2 column-major: H^T S, the structure factor of HD = S M^T
 * Statuses: SUBSFM_OK, SUBSFM_ERR_DEGENERATE (no finite answer: b in the plane,
 * a singular U, a rank-1 S), SUBSFM_ERR_LAPACK, SUBSFM_ERR_INTERNAL. Outputs
 * are written only on SUBSFM_OK; the state is updated then too. Cost
 * O(np m^2) (the capacitance of (10): 10 m columns) plus O(np m) per
 * inverse-iteration step; memory O(np m). */
SF_INTERNAL subsfm_status sf_planar_solve_system(double *z, double A[6], double normal[3], const double *xs,
                                         const double *ys, int np, const double *qr,
                                         const double *qtau, const double *S_full,
                                         const sf_planar_params *p, sf_planar_state *st,
                                         sf_planar_ws *ws);

#endif /* SUBSFM_SMALLBASE_PLANAR_H */
