/*
 * sb_driver.h - the rooms of the small-baseline driver (internal): what
 * subsfm_sb_solve (sb_solve.c) reads as
 *     validate (sb_options.c) -> layout (sb_layout.c) -> first factorization /
 *     rotation-only -> choose the motion (sb_select.c) or the forced solve ->
 *     far points -> outputs,
 * with Algorithm 1's iteration in sb_iterate.c and one file per method
 * family: sb_general.c, sb_linear.c, planar_method.c. The numerical steps
 * they call are declared in sb_internal.h.
 */
#ifndef SUBSFM_SB_DRIVER_H
#define SUBSFM_SB_DRIVER_H

#include "smallbase/sb_internal.h"
#include "core/dlr.h"

/* Depth of the Anderson acceleration of the outer iteration. */
#define SB_DEPTH 3
/* A solution re-projecting worse than this multiple of the noise level is
 * the wrong model (a correct fit gives about 1.4-1.7 times; measured): the
 * misfit fallback and the planar restarts (sb_select.c), and the far-point
 * check (sb_solve.c). */
#define SB_MISFIT 4.0

/* The workspace of one solve, laid out by sf_sb_layout (sb_layout.c). */
typedef struct sb_work {
    double *xs, *ys, *qr, *qtau, *q1;
    double *R, *R_prev;        /* [nf][9] */
    double *D, *A, *S, *s, *Vt;
    double *x, *x_prev;        /* the iterate (zeta, T) and the previous one: np + 3n each */
    double *zeta, *zeta_prev, *Tw, *T, *T_prev; /* zeta = x, T = x + np; the same in x_prev */
    double *saved_R, *saved_T, *saved_zeta; /* a solution kept while another candidate runs */
    double *ray_weight;        /* [nf][np]: 1 / (|x_p^i| |x_p|) of the rotation step */
    sf_anderson an;            /* Anderson history of the outer iteration over x */
    double *scratch;
    size_t scratch_doubles;
    double *persist;
    size_t persist_doubles;
    int *order;                /* [np], for the duplicate check */
} sb_work;

/* One solve: the caller's data, the adopted options and the workspace. */
typedef struct sb_problem {
    const double *x;
    int nf, np, n, kmin;
    const double *R_init;
    subsfm_sb_options o;
    sb_work w;
} sb_problem;

/* What one run of the iteration reports. */
typedef struct sb_outcome {
    int iterations, converged;
    double normal[3];
} sb_outcome;

/* ---- sb_options.c: options, the motion/method rules, input checks ---------- */
SF_INTERNAL subsfm_status sf_sb_adopt_options(subsfm_sb_options *o, const subsfm_sb_options *caller);
SF_INTERNAL subsfm_status sf_sb_check_options(const subsfm_sb_options *o);
SF_INTERNAL subsfm_status sf_sb_check_sizes(int nf, int np, const subsfm_sb_options *o);
SF_INTERNAL subsfm_status sf_sb_check_input(const double *x, int nf, int np, const double *R_init,
                                            int *order);
SF_INTERNAL int sf_sb_is_planar_method(int m);
/* The motion type a method implies, or AUTO when it works with any. */
SF_INTERNAL int sf_sb_motion_of_method(int m);
/* Fewest frames of a motion type (general 4, planar 3, linear 2). */
SF_INTERNAL int sf_sb_min_frames(int motion);
/* The method for a motion type when the caller left it to the library. */
SF_INTERNAL int sf_sb_method_for_motion(int motion, int method_opt, int np);
/* Whether a solve with these options can run a planar (dense) method. */
SF_INTERNAL int sf_sb_planar_possible(int motion_opt, int method_opt, int np);

/* ---- sb_layout.c: the one layout of the workspace ----------------------------- */
/* nb: the options' multiple_b_count (the planar methods' workspace grows with it). */
SF_INTERNAL subsfm_status sf_sb_layout(sf_arena *a, sb_work *w, int np, int nf, int method_opt,
                                       int motion_opt, int nb);
SF_INTERNAL subsfm_status sf_sb_measure(size_t *bytes, int np, int nf, int method_opt, int motion_opt,
                                        int nb);

/* ---- sb_iterate.c: Algorithm 1 ------------------------------------------------ */
/* Step 1 for every frame: from T = 0 (use_estimate = 0) or the current (T, zeta). */
SF_INTERNAL subsfm_status sf_sb_rotations(sb_problem *pb, int use_estimate);
/* Steps 2-3 at the current rotations: D (corrected when have_estimate), A = P D W, its SVD. */
SF_INTERNAL subsfm_status sf_sb_factor_current(sb_problem *pb, int have_estimate);
/* Algorithm 1 with the method from the start (T = 0 or R_init; start_ready:
 * the caller has just factored it). The solution is left in pb->w. */
SF_INTERNAL subsfm_status sf_sb_iterate(sb_problem *pb, int motion, int method, sb_outcome *out,
                                        int start_ready);

/* ---- the method steps (sf_sb_state of sb_internal.h) ------------------------ */
SF_INTERNAL subsfm_status sf_sb_step_general(sf_sb_state *st);       /* sb_general.c */
SF_INTERNAL subsfm_status sf_sb_step_linear(sf_sb_state *st);        /* sb_linear.c */
SF_INTERNAL subsfm_status sf_sb_step_linear_motion(sf_sb_state *st); /* sb_linear.c */

/* The persistent areas of the methods (st->persist, zeroed at the start of
 * each run of the iteration), typed and laid out by one function each, which
 * the size query (sb_layout.c) calls too. */
typedef struct sb_linear_persist {
    double t[3];                 /* LINEAR: the unit basis of Tw = t m^T */
    int bounded;                 /* the far-point bound is on (it stays on for the run) */
} sb_linear_persist;
typedef struct sb_linear_area {
    sb_linear_persist *p;
    double *m;                   /* [n] LINEAR: the magnitudes (persist) */
    double *zeta_new, *m_new, *Tw_new, *f; /* a candidate: [np], [n], [3n], and its flow [2np] */
} sb_linear_area;
SF_INTERNAL void sf_sb_linear_layout(sf_arena *a, sb_linear_area *L, int np, int n);   /* sb_linear.c */
typedef struct sb_general_area {
    double *zeta_new, *Tw_new;   /* the step-3a candidate: [np], [3n] */
} sb_general_area;
SF_INTERNAL void sf_sb_general_layout(sf_arena *a, sb_general_area *G, int np, int n); /* sb_general.c */

/* ||A - P Phi(zeta) Tw||^2 with the state's data. */
static inline double sf_sb_state_cost(const sf_sb_state *st, const double *zeta, const double *Tw)
{
    return sf_sb_cost(zeta, Tw, st->A, st->q1, st->xs, st->ys, st->np, st->n, st->scratch);
}

/* ---- sb_select.c: the motion type, one candidate at a time ------------------- */

/* Where a candidate's (R, T, zeta) live while others run. */
enum { SB_SLOT_CURRENT = 0, SB_SLOT_SAVED = 1 };

/* Kinds of candidates (sb_select.c's head comment: how to add one). */
typedef enum sb_candidate_kind {
    SB_CAND_FORCED = 0,          /* the caller's motion type */
    SB_CAND_FIRST_GUESS = 1,     /* the type detected at the starting rotations */
    SB_CAND_REDETECTED = 2,      /* the type the converged singular values show */
    SB_CAND_LINEAR_RECHECK = 3,  /* a planar answer re-solved as linear motion */
    SB_CAND_RESTART = 4,         /* a planar solve from another cone phase */
    SB_CAND_OTHER_TYPE = 5,      /* misfit: another type the frame count allows */
    SB_CAND_ANY_TYPE = 6         /* the detected types failed: every type */
} sb_candidate_kind;

typedef struct sb_candidate {
    int kind;                    /* sb_candidate_kind */
    int motion, method;
    sb_outcome outcome;          /* iterations, converged, normal */
    double residual;             /* reprojection RMS (sf_sb_reprojection_rms) */
    subsfm_status status;
    int slot;                    /* SB_SLOT_CURRENT or SB_SLOT_SAVED */
} sb_candidate;

/* sigma_hat: noise_sigma, or the RMS entry of H D W beyond rank 3, floored. */
SF_INTERNAL double sf_sb_noise_level(const double *s, int kmin, int np, int n, double noise_sigma);
/* Motion AUTO: the chosen candidate's solution in pb->w; *sigma the noise
 * level of the last detection. */
SF_INTERNAL subsfm_status sf_sb_choose_motion(sb_problem *pb, sb_candidate *best, double *sigma);
/* A forced motion type (with the planar restarts). */
SF_INTERNAL subsfm_status sf_sb_solve_forced(sb_problem *pb, int motion, sb_candidate *best);

#endif /* SUBSFM_SB_DRIVER_H */
