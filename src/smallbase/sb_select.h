/*
 * sb_select.h - the default solve of subsfm_sb_solve (issue 11): candidates of
 * every motion type, each fitted to the re-projection error, one model chosen
 * by a fit-plus-complexity criterion (Torr's GRIC), an honest report.
 * Nothing here is exported.
 *
 * Notation: a candidate is (R[nf][9], T[nf][3], X[np][3]) in the library's
 * convention (frame 0 the reference, R^0 = I, T^0 = 0, camera-i coordinates
 * R^i (X_p - T^i)), X the points in frame-0 coordinates. Its cost is
 *     F = sum_i sum_p || x_p^i - pi(R^i (X_p - T^i)) ||^2,  frames 0..nf-1,
 * the quantity the refinement (src/refine) minimises.
 */
#ifndef SUBSFM_SB_SELECT_H
#define SUBSFM_SB_SELECT_H

#include "core/core.h"

/* Models a candidate can stand for: the subsfm_motion values GENERAL, PLANAR,
 * LINEAR and ROTATION (points at infinity, T = 0). */
#define SF_SB_MODELS 5

/* One candidate answer: where it came from, the model it is fitted under, its
 * arrays (slices of the pipeline's workspace) and its fit. */
typedef struct sf_sb_candidate {
    int motion;           /* the model (subsfm_motion) it is fitted under */
    int method;           /* the subsfm_sb_method that started it */
    subsfm_status status; /* < 0: no answer */
    int converged;        /* its start's iteration met the tolerance */
    double *R, *T, *X;    /* nf x 9, nf x 3, np x 3 */
    double normal[3];     /* planar: the plane normal; else 0 */
    double cost;          /* F above; +inf when a point is behind a camera */
} sf_sb_candidate;

/* ---- The criterion (sb_select_criterion.c) ------------------------------------ */

/* Motion parameters k of a model over nf frames, the global scale removed:
 * general 6 (nf-1) - 1, planar 5 (nf-1) + 1 (the normal: 2), linear
 * 4 (nf-1) + 1 (the direction: 2), rotation 3 (nf-1). nf = 3: planar and
 * general are one model (two translations span a plane). */
SF_INTERNAL int sf_sb_motion_parameters(int motion, int nf);

/* Dimension d of the structure of one track: 3 (a point), 2 for rotation
 * only (a direction). */
SF_INTERNAL int sf_sb_structure_dimension(int motion);

/* e[np]: each track's sum over the frames of its squared image residual
 * under (R, T, X). Returns the total F, or +inf when a point lies at or
 * behind a camera. Cost O(nf np). */
SF_INTERNAL double sf_sb_track_costs(double *e, const double *x, int nf, int np,
                                     const double *R, const double *T, const double *X);

/* The noise variance the fits imply: min over the fitted models of
 * F_m / (N - P_m), N = 2 nf np observations, P_m = k_m + d_m np the
 * model's parameters (the unbiased estimate of the richest model that fits;
 * a model in the wrong basin only raises its own F). fits[m] = F_m or +inf. */
SF_INTERNAL double sf_sb_noise_variance(const double fits[SF_SB_MODELS], int nf, int np);

/* Torr's GRIC for nf views: sum_p min(e_p / s2, 2 (r - d)) + log(r) d np
 * + log(r np) k, r = 2 nf the dimension of one track, d and k as above. */
SF_INTERNAL double sf_sb_gric(const double *e, int nf, int np, int motion, double s2);

/* The 0.999 quantile of chi2 with q degrees of freedom (Wilson-Hilferty:
 * q (1 - 2/(9q) + z sqrt(2/(9q)))^3, z = 3.09; within 1% from q = 3 on). */
SF_INTERNAL double sf_sb_chi2_quantile_999(double q);

/* The 0.999 quantile of the F distribution with d1, d2 degrees of freedom
 * (Paulson's approximation; +inf when d2 is too small for it). */
SF_INTERNAL double sf_sb_f_quantile_999(double d1, double d2);

/* The selection's outcome: the detected model (GRIC), the model of the
 * answer, the runner-up by GRIC and its margin (in units of s2), the noise
 * variance used. */
typedef struct sf_sb_choice {
    int motion, answer, runner_up;
    double margin, s2;
} sf_sb_choice;

/* Chooses from the fitted models' GRIC g[m] and costs fits[m] (+inf where
 * none; m a subsfm_motion; s2 in ch->s2): ch->motion the model GRIC detects
 * (sf_sb_gric, a simpler model displacing a richer one only by more than
 * log(r np)); ch->answer ROTATION when that is detected, else the
 * translation model of least F: the unconstrained optimum (docs/smallbase.md,
 * "The answer: the unconstrained optimum"). ch->motion = 0 when no model fitted. */
SF_INTERNAL void sf_sb_choose_model(sf_sb_choice *ch, const double g[SF_SB_MODELS],
                                    const double fits[SF_SB_MODELS], int nf, int np);

/* ---- Fits under a model (sb_select_fit.c) ------------------------------------- */

/* Lowers F of a candidate under the models that the calibrated refinement
 * does not cover: LINEAR (T^i = m_i t, t fixed) and ROTATION (T = 0) by
 * alternating Gauss-Newton steps on each point (X_p) and each frame (the
 * rotation and m_i), `rounds` times, keeping only rounds that lower F.
 * Returns the final F. Cost O(rounds nf np). */
SF_INTERNAL double sf_sb_fit_alternating(sf_sb_candidate *c, const double *x, int nf, int np,
                                         int rounds);

/* A rotation-only candidate from the data alone: R^i by orthogonal
 * Procrustes of the rays of frame i on those of frame 0 (the T = 0 rotation
 * step), X_p the frame-0 rays; then sf_sb_fit_alternating. */
SF_INTERNAL subsfm_status sf_sb_rotation_candidate(sf_sb_candidate *c, const double *x, int nf,
                                                   int np, int rounds);

/* DEGENERATE when the points of the answer lie on one line within the noise
 * (RMS distance from their best line below 3 sigma times their median depth,
 * sigma the noise in normalised units, or below 1e-6 of their RMS spread
 * along it; points beyond 10 median depths, far points, left out): the
 * images then fix no rotation about that line. scratch: np doubles. */
SF_INTERNAL subsfm_status sf_sb_structure_check(const double *X, int np, double sigma,
                                              double *scratch);

/* DEGENERATE when the images of every frame lie on a 2-D line within the
 * noise: the mean square distance of the images from each frame's best line
 * (nf (np - 2) degrees of freedom) is at most the F distribution's 0.999
 * quantile times s2, the fits' variance estimate of `dof` degrees of freedom
 * (the ratio of two variance estimates). Then the points lie on one 3-D line
 * (or on a plane through every camera centre) and fix no rotation about it:
 * no answer is right. Cost O(nf np). */
SF_INTERNAL subsfm_status sf_sb_collinear_check(const double *x, int nf, int np, double s2,
                                                double dof);

/* The k-th smallest (k from 0) of v[0..n-1], v reordered (sb_robust.c). */
SF_INTERNAL double sf_sb_kth_smallest(double *v, size_t n, size_t k);

/* ---- The wide-baseline start (sb_wide.c) -------------------------------------- */

/* Doubles of scratch sf_sb_wide_candidate needs for np points. */
SF_INTERNAL size_t sf_sb_wide_scratch_doubles(int np);

/* A general-motion candidate that does not rest on the small-baseline
 * approximation: the eight-point essential matrix of the widest pair (0, j)
 * (j by the median parallax under the rotations R_rotation, nf x 9, or the
 * last frame when NULL), its pose by cheirality, the points triangulated from
 * the pair, the other frames resected by the DLT. Exact on noise-free data.
 * np >= 8. Statuses: SUBSFM_OK, or an error when the pair or a resection
 * is degenerate or the points do not lie in front. Cost O(nf np). */
SF_INTERNAL subsfm_status sf_sb_wide_candidate(sf_sb_candidate *c, const double *x, int nf, int np,
                                               const double *R_rotation, double *scratch);

/* ---- The default solve (sb_pipeline.c) ---------------------------------------- */

/* Whether subsfm_sb_solve runs the default solve for these options (and,
 * _to, for np points). */
SF_INTERNAL int sf_sb_pipeline_applies(const subsfm_sb_options *o);
SF_INTERNAL int sf_sb_pipeline_applies_to(const subsfm_sb_options *o, int np);

/* Workspace bytes of sf_sb_pipeline_solve (o already validated). */
SF_INTERNAL subsfm_status sf_sb_pipeline_workspace(size_t *bytes, int nf, int np,
                                                   const subsfm_sb_options *o);

/* Writes the report `full` into the caller's `rep` (may be NULL) up to the
 * caller's struct_size (sb_solve.c; shared with the default solve). */
SF_INTERNAL void sf_sb_write_report(subsfm_sb_report *rep, const subsfm_sb_report *full);
/* SUBSFM_OK when rep->struct_size is a published layout of subsfm_sb_report,
 * else SUBSFM_ERR_BAD_STRUCT_SIZE. */
SF_INTERNAL subsfm_status sf_sb_check_report_size(const subsfm_sb_report *rep);

/* The default solve; the arguments as subsfm_sb_solve, o adopted and
 * checked, sizes checked. */
SF_INTERNAL subsfm_status sf_sb_pipeline_solve(double *R, double *T, double *Z,
                                               subsfm_sb_report *report, const double *x, int nf,
                                               int np, const double *R_init,
                                               const subsfm_sb_options *o, void *workspace,
                                               size_t workspace_size);


/* The layers of subsfm_sb_solve (sb_solve.c), each calling only those below
 * it: sf_sb_solve_complete is the default pipeline where it applies, else
 * sf_sb_solve_paper, the paper's forced path (never the pipeline, never the
 * robust mode). Arguments and statuses as subsfm_sb_solve; the size queries
 * pair with them. */
SF_INTERNAL subsfm_status sf_sb_solve_paper(double *R, double *T, double *Z,
                                            subsfm_sb_report *report, const double *x, int nf,
                                            int np, const double *R_init,
                                            const subsfm_sb_options *opts, void *workspace,
                                            size_t workspace_size);
SF_INTERNAL subsfm_status sf_sb_solve_complete(double *R, double *T, double *Z,
                                               subsfm_sb_report *report, const double *x, int nf,
                                               int np, const double *R_init,
                                               const subsfm_sb_options *opts, void *workspace,
                                               size_t workspace_size);
SF_INTERNAL subsfm_status sf_sb_paper_workspace_size(size_t *bytes, int nf, int np,
                                                     const subsfm_sb_options *opts);
SF_INTERNAL subsfm_status sf_sb_complete_workspace_size(size_t *bytes, int nf, int np,
                                                        const subsfm_sb_options *opts);

#endif
