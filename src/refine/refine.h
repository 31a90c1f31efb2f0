/*
 * refine.h - internal interface of src/refine: a Levenberg-Marquardt engine
 * for problems whose residuals come in 2-vectors r_ip, each depending on the
 * parameters of one camera i (a few entries of the camera vector, listed per
 * camera) and on the 3 parameters of one point p. The engine eliminates the
 * point blocks (Schur complement) and solves the reduced camera system by
 * Cholesky; the calibrated and projective problems supply residuals,
 * Jacobians and the update of their state.
 */
#ifndef SUBSFM_REFINE_INTERNAL_H
#define SUBSFM_REFINE_INTERNAL_H

#include "core/core.h"

/* Largest number of camera unknowns one observation depends on. */
#define SF_LM_MAX_CAM_NNZ 12
/* Largest reduced camera system: LAPACK indexes its nc x nc matrix with an
 * int, so nc^2 must stay below 2^31 (46340^2 = 2147395600). */
#define SF_LM_MAX_CAMERA_UNKNOWNS 46340
/* Largest magnitude of an observed coordinate (calibrated: normalised units,
 * projective: pixels): beyond it a squared residual could overflow. */
#define SF_REFINE_MAX_OBSERVATION 1e100

/* The observations, point by point: those of point p are k = first[p] ..
 * first[p+1] - 1, made by the cameras cam[k] in increasing order. Only the
 * observations made are listed (a visibility mask drops the others), so the
 * engine's cost is linear in their number. */
typedef struct sf_lm_obs {
    size_t n_obs;
    size_t *first; /* [np + 1] */
    int *cam;      /* [n_obs] */
} sf_lm_obs;

typedef struct sf_lm_problem {
    int nf;               /* cameras */
    int np;               /* points, 3 unknowns each */
    int nc;               /* unknowns of the reduced camera system */
    int nnz;              /* camera unknowns per observation, <= SF_LM_MAX_CAM_NNZ */
    const int *cam_index; /* [nf][nnz]: index into the camera unknowns, -1 for none */
    const sf_lm_obs *obs; /* the observations made */
    size_t state_len;     /* doubles of one state */
    void *ctx;
    /* r[n_obs][2] at state; 0, or nonzero when the state is not admissible
     * (a point behind a camera or at infinity). */
    int (*residuals)(void *ctx, const double *state, double *r);
    /* Jc[n_obs][2][nnz] (columns as cam_index of the camera), Jp[n_obs][2][3]
     * at a state that residuals() found admissible (the engine keeps the
     * residuals it evaluated there: one pass over the observations less);
     * may update ctx (local bases) for the next retract. */
    subsfm_status (*linearize)(void *ctx, const double *state, double *Jc, double *Jp);
    /* out = in (+) step (camera part dc[nc], point part dp[np][3]) about the
     * last linearised state; returns a dimensionless size of the step (the
     * largest relative change of a parameter block). */
    double (*retract)(void *ctx, double *out, const double *in, const double *dc,
                      const double *dp);
    /* 1 when a step's coordinates mean the same about every state (retract
     * does not depend on the last linearisation): the engine may then take
     * chord steps (lm.c); 0 for the projective problem's tangent bases. */
    int chord_steps;
    /* 1 when the engine may stop by the estimate's uncertainty
     * (subsfm_refine_options.uncertainty_tolerance, lm.c): the residuals are
     * the observations' errors, independent and of equal variance, so that
     * sigma^2 (J^T J)^{-1} is the estimate's covariance; the calibrated problem. */
    int statistical_stop;
} sf_lm_problem;

typedef struct sf_lm_loss {
    int type;     /* subsfm_refine_loss */
    double c2;    /* squared scale, in the units of the squared residuals */
} sf_lm_loss;

/* Slices of the engine's workspace (NULL while measuring). Per observation
 * k: r, Jc, Jp, weight and G_k = w_k Jp_k L_p^{-T}; per point: the 3x3 blocks
 * V_p and their damped Cholesky factors L_p; per camera slot (nf x nnz):
 * gradient, diagonal of U and the step; the reduced camera system in camera
 * blocks (the lower block triangle, nnz x nnz each) and gathered (nc x nc). */
typedef struct sf_lm_work {
    double *state_a, *state_b;
    double *r, *r_new, *weight;     /* n_obs x 2, n_obs x 2, n_obs */
    double *Jc, *Jp, *G;            /* n_obs x 2 x nnz, n_obs x 2 x 3, n_obs x 2 x 3 */
    double *V, *L;                  /* np x 3 x 3 */
    double *gp, *Dp, *h, *dp;       /* 3 np each */
    double *gcb, *ucb, *dcb, *rhsb; /* nf x nnz each */
    double *Sb;                     /* nf (nf + 1) / 2 blocks of nnz x nnz */
    double *Ub;                     /* nf blocks of nnz x nnz: U by camera (dense visibility) */
    double *panel;                  /* nc x 3 SF_LM_PANEL_POINTS: A_p of a chunk of points */
    double *S;                      /* nc x nc (column-major, lower triangle) */
    double *gc, *Dc, *Uc, *dc, *rhs;/* nc each */
    int *free_cam;                  /* nf: 1 when the camera has unknowns */
    int dense;                      /* every point observed by every camera, and the panels
                                       cheaper than the pairs (lm_schur.c) */
    int injective;                  /* no two camera slots share an unknown */
} sf_lm_work;

/* Points per panel of the dense Schur complement (lm_schur.c). */
#define SF_LM_PANEL_POINTS 16

SF_INTERNAL void sf_lm_layout(sf_arena *a, int nf, int np, size_t n_obs, int nc, int nnz,
                              size_t state_len, sf_lm_work *w);

/* Observation lists in the workspace (nf np entries at most). */
SF_INTERNAL void sf_lm_obs_layout(sf_arena *a, int np, size_t n_obs, sf_lm_obs *o);
/* The list of the observations visible[nf][np] marks (NULL: all), point by point. */
SF_INTERNAL void sf_lm_obs_build(sf_lm_obs *o, const unsigned char *visible, int nf, int np);
/* The number of entries visible marks (NULL: nf np). */
SF_INTERNAL size_t sf_lm_obs_count(const unsigned char *visible, int nf, int np);

/* The engine's normal equations (gradient_only: the weights and the
 * gradient, leaving V, U and the scaling of the factored system), its damped
 * step (forms and factors the reduced camera system) and its chord step (the
 * factored system of the last damped step, the gradient now in the
 * workspace) (lm_schur.c). */
SF_INTERNAL double sf_lm_normal_equations(const sf_lm_problem *pb, const sf_lm_loss *loss,
                                          int gradient_only, sf_lm_work *w);
SF_INTERNAL subsfm_status sf_lm_damped_step(const sf_lm_problem *pb, double mu, sf_lm_work *w);
SF_INTERNAL subsfm_status sf_lm_chord_step(const sf_lm_problem *pb, sf_lm_work *w);
SF_INTERNAL double sf_lm_loss_weight(const sf_lm_loss *l, double s);
/* 1 when, every point seen by every camera, the Schur term by panels of points
 * costs fewer instructions than by pairs of observations (lm_schur.c). */
SF_INTERNAL int sf_lm_panels_cheaper(const sf_lm_problem *pb);
/* The Schur term by panels (lm_panels.c): S := U (lower triangle), point p
 * as the panel's q-th column block (zeroed at q = 0), and S -= A A^T for the
 * q points of the panel. */
SF_INTERNAL void sf_lm_panel_start(const sf_lm_problem *pb, sf_lm_work *w);
SF_INTERNAL void sf_lm_panel_add(const sf_lm_problem *pb, sf_lm_work *w, int p, int q);
SF_INTERNAL void sf_lm_panel_subtract(const sf_lm_problem *pb, sf_lm_work *w, int q);

typedef struct sf_lm_result {
    double initial_cost, final_cost;
    int iterations, accepted, termination;
    const double *state; /* the buffer holding the result: w->state_a or w->state_b */
} sf_lm_result;

/* Runs LM from the state in w->state_a. cost_history may be NULL. Returns
 * SUBSFM_OK or SUBSFM_NOT_CONVERGED (result written), or an error from the
 * problem's linearize or SUBSFM_ERR_POINT_AT_INFINITY for a start state that
 * is not admissible. */
SF_INTERNAL subsfm_status sf_lm_run(sf_lm_result *res, double *cost_history,
                                    const sf_lm_problem *pb, const sf_lm_loss *loss,
                                    const subsfm_refine_options *opts, sf_lm_work *w);

/* The options in force: defaults for NULL, a copy otherwise.
 * SUBSFM_ERR_BAD_STRUCT_SIZE or SUBSFM_ERR_BAD_OPTION on bad input. */
SF_INTERNAL subsfm_status sf_refine_read_options(subsfm_refine_options *out,
                                                 const subsfm_refine_options *opts);
SF_INTERNAL subsfm_status sf_refine_check_report(const subsfm_refine_report *report);
SF_INTERNAL void sf_refine_write_report(subsfm_refine_report *report, const sf_lm_result *res);

/* The loss in force: c2 = scale^2 in the units of the squared residuals
 * (scale = loss_scale_px / focal_px for the calibrated problem, loss_scale_px
 * for the projective one). SUBSFM_ERR_BAD_OPTION for a robust loss whose c2
 * is not a normal double (it would underflow to 0 or overflow). */
SF_INTERNAL subsfm_status sf_lm_loss_init(sf_lm_loss *loss, int type, double scale);

/* Tracks in the layout obs[nf][np][2], visible[nf][np] (NULL: all observed;
 * unobserved entries are never read). The number of tracks that differ from
 * every other in some observation, and how many observations those carry;
 * order[np] is scratch. Cost O(np log np) track comparisons. */
SF_INTERNAL void sf_refine_distinct_tracks(int *n_distinct, long *obs_distinct, int *order,
                                           const double *obs, const unsigned char *visible,
                                           int nf, int np);
/* SUBSFM_ERR_DEGENERATE when the distinct tracks give fewer residuals than
 * their unknowns (camera_unknowns + 3 per distinct track); order[np] scratch. */
SF_INTERNAL subsfm_status sf_refine_check_distinct_tracks(int *order, const double *obs,
                                                          const unsigned char *visible, int nf,
                                                          int np, long camera_unknowns);
/* The rules of subsfm_refine_solve_visible() for its mask (header), with
 * `unknowns` the camera unknowns; SUBSFM_OK for visible = NULL. */
SF_INTERNAL subsfm_status sf_refine_check_calibrated_mask(const unsigned char *visible, int nf,
                                                          int np, long unknowns);
/* 1 when v[k] 2^e is finite for every k < n: the solvers work in units
 * where the start's blocks have entries below 1 and multiply back by 2^e at
 * the end; a result grown past DBL_MAX in the caller's units is refused. */
SF_INTERNAL int sf_refine_fits_scaled(const double *v, size_t n, int e);
/* out[k] = ldexp(in[k], e) for k < n (out may be in), bit for bit. */
SF_INTERNAL void sf_refine_scale_pow2(double *out, const double *in, size_t n, int e);
/* 1 when every observed coordinate is finite and at most
 * SF_REFINE_MAX_OBSERVATION in magnitude. */
SF_INTERNAL int sf_refine_observations_usable(const double *obs, const unsigned char *visible,
                                              int nf, int np);

/* subsfm_refine_solve_visible() with the engine's chord steps (lm.c) on (1,
 * what the public entry points do) or off (0: every step a damped step on a
 * new Jacobian, the engine before issue 12's chord steps; for the tests that
 * compare linear algebra against an older engine's outputs). */
SF_INTERNAL subsfm_status sf_refine_solve_calibrated(double *R_out, double *T_out, double *Z_out,
                                                     double *X_out, double *normal_out,
                                                     subsfm_refine_report *report,
                                                     double *cost_history, const double *x,
                                                     const unsigned char *visible, const double *R,
                                                     const double *T, const double *Z,
                                                     const double *X, const double *normal, int nf,
                                                     int np, const subsfm_refine_options *opts,
                                                     void *workspace, size_t workspace_size,
                                                     int chord_steps);

/* Probes for the tests: build the problem exactly as the solver does, move
 * the start by delta (camera unknowns then point unknowns, n_unknowns in all;
 * NULL for none) through the problem's own update, and write the residuals
 * r[nf*np*2] there and, when J is not NULL, the dense Jacobian
 * J[nf*np*2][n_unknowns] (row-major) at that state. *n_unknowns receives the
 * count (pass r = NULL to only ask for it). ws as the solver's workspace. */
SF_INTERNAL subsfm_status sf_refine_calibrated_probe(double *r, double *J, int *n_unknowns,
                                                     const double *delta, const double *x,
                                                     const double *R, const double *T,
                                                     const double *X, const double *normal,
                                                     int nf, int np, int planar, void *ws,
                                                     size_t ws_size);
SF_INTERNAL subsfm_status sf_refine_projective_probe(double *r, double *J, int *n_unknowns,
                                                     const double *delta, const double *u,
                                                     const double *P, const double *X, int m,
                                                     int n, void *ws, size_t ws_size);

#endif /* SUBSFM_REFINE_INTERNAL_H */
