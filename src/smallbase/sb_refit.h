/*
 * sb_refit.h - what the refit (sb_refit.c) and its structured step
 * (sb_refit_structured.c) share, and the two small kernels the direction
 * refinement uses too (internal).
 */
#ifndef SUBSFM_SB_REFIT_H
#define SUBSFM_SB_REFIT_H

#include "smallbase/sb_internal.h"

/* Phi(zeta) (2np x 3, ld 2np), then projected: P Phi(zeta). */
SF_INTERNAL void sf_sb_projected_phi(double *phi, const double *zeta, const double *q1, const double *xs,
                                     const double *ys, int np);
/* b (3 x nrhs) := N^-1 b for the symmetric positive definite 3 x 3 N; 0 when N is singular. */
SF_INTERNAL int sf_sb_solve_spd3(const double N[9], double *b, int nrhs);
/* The Jacobian of Tw's column k in the motion parameters theta (FREE: Tw;
 * BASIS: V, M): Dt (3 x count) and the parameter indices idx; returns count. */
SF_INTERNAL int sf_sb_motion_jacobian(double *Dt, int *idx, const double *theta, int k, int np, int mode, int r);
/* Motion parameters: FREE 3n, BASIS 3r + r n. */
SF_INTERNAL int sf_sb_motion_nparams(int n, int mode, int r);

#define SG_Z 20 /* point-block columns: W' (9) | vec F (9) | u | g_z */

typedef struct sg_system {
    int np, n, qm, mode, r; /* r: the BASIS rank */
    double *Z;            /* np x 20: W' | vec F | u | g_z, rows scaled by dh */
    double *Dz, *w2, *dh; /* np: Dz_p, |W_p|^2, the current row scale of Z */
    double *phi, *f;      /* P Phi (2np x 3), a residual column (2np) */
    double *H, *C, *X, *Q, *Le, *Nmm, *S, *T1, *gm, *dm, *coef, *R, *ev, *work;
    size_t lwork;
    double PtP[9];        /* (P Phi)^T (P Phi) */
    double KF[9], sum_dz, sum_w2; /* FREE: for the gauge weight (sg_free_mu) */
    double TT[9];         /* sum_k t_k t_k^T */
    const double *Tw;     /* the translations of the assembly (3 x n) */
    double mu;            /* BASIS: the gauge weight (FREE: computed per damping) */
    double dzmax;
} sg_system;

/* Doubles of the structured step's work (sets *ov on overflow). */
SF_INTERNAL size_t sf_sb_sg_doubles(int np, int n, int mode, int r, int *ov);
/* The system's slices in work[doubles] (doubles from sf_sb_sg_doubles). */
SF_INTERNAL void sf_sb_sg_layout(sg_system *s, double *work, size_t doubles, int np, int n, int mode, int r);
/* The normal equations at theta (Tw its translations), undamped. */
SF_INTERNAL subsfm_status sf_sb_sg_assemble(sg_system *s, const double *theta, const double *Tw, int r,
                                            const double *A, const double *q1, const double *xs,
                                            const double *ys);
/* delta := the step with damping lambda. */
SF_INTERNAL subsfm_status sf_sb_sg_solve(sg_system *s, double *delta, double lambda);

#endif /* SUBSFM_SB_REFIT_H */
