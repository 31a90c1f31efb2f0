/*
 * planar.h - the planar-motion translation/depth steps of paper 000, section 3
 * (internal). Each step takes the rank-2 structure factor of HD and returns
 * the inverse depths, the plane normal and the 3x2 matrix A with T = A M^T.
 *
 * Notation (derived once, checked numerically on noise-free data):
 *   z = {Z^-1};  Phi(z) v = Phi_v z, where Phi_v (2np x np) is diagonal per
 *   block: (Phi_v z)_p = (-v_x + v_z x_p) z_p, (Phi_v z)_{np+p} = (-v_y + v_z y_p) z_p;
 *   H Phi(z) v = H_v z with H_v = -v_x H_x - v_y H_y + v_z H_z (linear in v).
 *   Missing equation (9): with V = [a1 + v1 b, a2 + v2 b],
 *       (H_a1 + v1 H_b) z = S U_1,   (H_a2 + v2 H_b) z = S U_2,
 *   under which the printed signs of (6)-(11) agree.
 *   N_b H (N_b annihilates the columns of H_b) is computed without H as the
 *   rows of Q^T beyond np+3, with Q from the Householder QR of [Psi | Phi_b]:
 *   both are orthonormal bases of the complement of range([Psi, Phi_b]).
 *
 * Conventions: matrices column-major; S_full is H^T S (2np x 2), i.e. the
 * structure factor of HD mapped back to displacement space, so that the
 * steps do not depend on the basis the caller chose for H.
 */
#ifndef SUBSFM_SMALLBASE_PLANAR_H
#define SUBSFM_SMALLBASE_PLANAR_H

#include "core/core.h"

typedef enum sf_planar_method {
    SF_PLANAR_SINGLE_B = 0,      /* one b: the current normal (first: best of X, Y, Z) */
    SF_PLANAR_MULTIPLE_B = 1,    /* Algorithm 2 */
    SF_PLANAR_INTERSECTION = 2,  /* Algorithm 3 */
    SF_PLANAR_HYBRID = 3,        /* section 3.3: depth from (10), normal and T from (13) */
    SF_PLANAR_KNOWN_NORMAL = 4   /* V fixed by a caller's normal: (5) solved for z and U */
} sf_planar_method;

/* Fewest points every planar step accepts: (15) has 4np-6 rows for 3np+4
 * unknowns and needs a one-dimensional null space. */
#define SF_PLANAR_MIN_POINTS 9
/* Most b's of the multiple-b system. */
#define SF_PLANAR_MAX_B 8

typedef struct sf_planar_params {
    int method;                  /* sf_planar_method */
    int m;                       /* number of b's (multiple b, hybrid), 2..SF_PLANAR_MAX_B */
    double alpha;                /* cone angle of the b's around the normal, radians */
    double known_normal[3];      /* SF_PLANAR_KNOWN_NORMAL: unit normal */
} sf_planar_params;

/* What a planar step carries from one iteration to the next. */
typedef struct sf_planar_state {
    double normal[3];            /* current unit normal, valid when have_normal */
    int have_normal;
    sf_rng rng;                  /* draws of the cone of b's */
} sf_planar_state;

/* Workspace slices of one planar step (filled by sf_planar_layout). */
typedef struct sf_planar_ws {
    int np, kmax, lda_acc;
    size_t lwork;
    const double *x0;            /* the step's frame-0 coordinates (set by sf_planar_step) */
    double *s_full;              /* copy of S_full (2np x 2) */
    double *zbest;               /* np: depths kept aside between sub-steps */
    double *psi, *psi_tau;       /* QR of Psi (2np x 3) */
    double *s_h;                 /* Q_psi^T S_full (2np x 2): rows 3.. are S in H coordinates */
    double *qs;                  /* orthonormal basis of S in H coordinates ((2np-3) x 2) */
    double *bq, *bq_tau;         /* QR of [Psi | Phi_b] (2np x (np+3)) */
    double *cbuf;                /* 2np x (2np+2) scratch: [Phi_a1 | Phi_a2 | S_full], H_v blocks */
    double *vecs;                /* 2np x 8 scratch vectors */
    double *acc, *acc_tau, *sol, *sv; /* row accumulator (lda_acc x kmax), solution, singular values */
    double *ls_a, *ls_b;         /* 2(2np-3) x 3 least squares and its right-hand side */
    double *work;                /* LAPACK scratch, lwork doubles */
} sf_planar_ws;

/* Reserves every slice a step with these parameters needs. */
SF_INTERNAL void sf_planar_layout(sf_arena *a, int np, const sf_planar_params *p, sf_planar_ws *ws);

SF_INTERNAL void sf_planar_state_init(sf_planar_state *st, uint64_t seed);

/* One translation/depth step for planar motion.
 *   z[np]     out: inverse depths up to scale, sum(z) > 0
 *   A[6]      out: 3x2 column-major, T = A M^T with M the right factor of HD
 *   normal[3] out: unit plane normal, largest-magnitude component positive
 *   x0[np][2] frame-0 normalised coordinates (row-major)
 *   S_full    2np x 2 column-major: H^T S, the structure factor of HD = S M^T
 * Statuses: SUBSFM_OK, SUBSFM_ERR_DEGENERATE (no finite answer: b in the plane,
 * a singular U, a rank-1 S), SUBSFM_ERR_LAPACK, SUBSFM_ERR_INTERNAL. Outputs
 * are written only on SUBSFM_OK. */
SF_INTERNAL subsfm_status sf_planar_step(double *z, double A[6], double normal[3], const double *x0,
                                         int np, const double *S_full, const sf_planar_params *p,
                                         sf_planar_state *st, sf_planar_ws *ws);

#endif /* SUBSFM_SMALLBASE_PLANAR_H */
