/* projective.h - internal interface between the projective problem of
 * src/refine (projective.c: parameterisation, callbacks, set-up) and its
 * entry points (projective_solve.c: checks, the visibility mask, outputs). */
#ifndef SUBSFM_REFINE_PROJECTIVE_H
#define SUBSFM_REFINE_PROJECTIVE_H

#include "refine.h"

#define NNZ_P 11     /* tangent directions of a camera P_i */
#define NNZ_SLOTS 12 /* its slots in the engine: the 11, padded to an even count (lm_schur.c) */
#define GAUGE_COLS 5 /* vec(P_1) and the 4 vec(e e_k^T) */

typedef struct sf_proj_ctx {
    int m, n;
    int *expP, *expX;    /* the state's P_i, X_j are the caller's times 2^-exp */
    const double *u;     /* u[m][n][2], the caller's */
    const sf_lm_obs *obs; /* the observations made, point by point */
    int *cam_index;      /* [m][11] */
    double C0[4];        /* centre of camera 0 */
    double *BP;          /* [m][12][11] bases of the P_i (row-major); frame 0 unused */
    double *BX;          /* [n][4][3] bases of the X_j */
    double *gauge;       /* 12 x 5, then 12 x 12 (column-major) */
    double *Q, *tau, *work;
    size_t lwork;
    size_t oX;           /* offset of the points in a state: P[m][12] then X[n][4] */
} sf_proj_ctx;

typedef struct sf_proj_slices {
    int *cam_index, *order, *expP, *expX;
    sf_lm_obs obs;
    double *BP, *BX, *gauge, *Q, *tau, *work;
    size_t lwork;
} sf_proj_slices;

/* Camera unknowns of the reduced system: 11 m less P_0's 11 and P_1's 4 gauge directions. */
SF_INTERNAL long sf_proj_camera_unknowns(int m);
/* SUBSFM_ERR_BAD_SIZE for counts out of range, the int index limits among
 * them (the dense residual count; a mask's own count is checked with it). */
SF_INTERNAL subsfm_status sf_proj_check_sizes(int m, int n);
/* Binds the slices for n_obs observations in ws (the size query measures the same layout). */
SF_INTERNAL void sf_proj_layout(sf_arena *a, int m, int n, size_t n_obs, sf_proj_slices *s,
                                sf_lm_work *w);
SF_INTERNAL subsfm_status sf_proj_bind_workspace(sf_proj_slices *sl, sf_lm_work *w, int m, int n,
                                                 size_t n_obs, void *ws, size_t ws_size);
/* Fills ctx, the problem (the observations visible marks, NULL: all) and the
 * normalised start state in w->state_a. */
SF_INTERNAL subsfm_status sf_proj_setup(sf_proj_ctx *c, sf_lm_problem *pb, sf_proj_slices *sl,
                                        sf_lm_work *w, const double *u,
                                        const unsigned char *visible, const double *P,
                                        const double *X, int m, int n);
SF_INTERNAL subsfm_status sf_proj_linearize(void *ctx, const double *s, double *Jc,
                                            double *Jp);
SF_INTERNAL double sf_proj_retract(void *ctx, double *out, const double *in, const double *dc,
                                   const double *dp);
/* The residuals at state s (0, or nonzero when a projection is at infinity). */
SF_INTERNAL int sf_proj_residuals(const sf_proj_ctx *c, const double *s, double *r);

/* projective_triangulate.c: the least-cost point of one track of k views
 * (P[k][12], uv[k][2] gathered) with the cameras fixed, from the starts
 * X_start (may be NULL), the DLT of all views and the two-view optima
 * (Hartley-Sturm) of pairs of views; returns its sum of squared errors
 * (INFINITY when no start is admissible, X then unwritten). work: the 4 x 4
 * eigen-solver's lwork doubles (sf_sym_eig_lwork('V', 4)). */
SF_INTERNAL double sf_proj_track_optimal(double X[4], const double *P, const double *uv, int k,
                                         const double *X_start, double *work, size_t lwork);

#endif /* SUBSFM_REFINE_PROJECTIVE_H */
