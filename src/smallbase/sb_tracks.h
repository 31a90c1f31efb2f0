/*
 * sb_tracks.h - small-baseline SfM of real tracks (issue 13): tracks that are
 * not seen in every frame (a visibility mask) and gross outlier tracks (the
 * robust mode). The solver of paper 000 (subsfm_sb_solve) runs on the complete
 * tracks, or on subsets of them; these files score every track against its
 * cameras, keep the inliers and finish with the masked refinement.
 *
 *   sb_tracks.c   the driver subsfm_sb_solve_visible: checks, workspace layout,
 *                 stage 1 (solve on the complete tracks), stage 2 (refinement).
 *   sb_robust.c   the consensus over small subsets, the per-track fit of given
 *                 cameras (triangulated inverse depth, residual distances) and
 *                 the inlier rule.
 *   sb_robust_keep.c  the auto mode's choice between the robust answer and the
 *                 all-track optimum.
 * Nothing here is exported.
 */
#ifndef SUBSFM_SB_TRACKS_H
#define SUBSFM_SB_TRACKS_H

#include "subsfm.h"
#include "core/core.h"

/* Consensus subset size: the solver's floor (SUBSFM_SB_MIN_POINTS). */
#define SB_ROBUST_SUBSET SUBSFM_SB_MIN_POINTS
/* Iterations of a hypothesis' solve at most. */
#define SB_SUBSET_ITERATIONS 30
/* Inlier solves of step 3 at most. */
#define SB_ROBUST_MAX_SOLVES 4
/* Internal robust mode (never an option value): the auto mode's test fired
 * on the default answer; the robust stage, whose answer is kept only when it
 * rejects a track. */
#define SB_ROBUST_CONFIRM 3
/* Internal robust mode: the test fired on a default answer held in the
 * outputs R, T, Z; the robust stage, whose answer is kept only when it rejects
 * a track and moves the inliers' fit beyond their noise
 * (sf_sbt_robust_answer_moves); else the default answer stays, the tracks set
 * aside marked as suspects. */
#define SB_ROBUST_CONSEQUENCE 4
/* Default and largest robust_hypotheses. */
#define SB_ROBUST_HYPOTHESES 200
#define SB_ROBUST_HYPOTHESES_MAX 10000

/* What the driver hands the robust stage: the tracks, their mask, the
 * workspace slices both use. Arrays in the public layouts. */
typedef struct sb_tracks {
    const double *x;              /* [nf][np][2] */
    const unsigned char *visible; /* [nf][np] or NULL */
    int nf, np;
    const subsfm_sb_options *o;   /* the plain solve's options (robust = 0) */
    subsfm_sb_options o_subset;   /* a hypothesis' (the paper's path: select = 0; bounded
                                     iterations, no restarts) */
    subsfm_sb_options o_local;    /* a hypothesis' inliers (the paper's path) */
    /* workspace */
    double *xs;                   /* [nf][np][2] a compacted sub-problem */
    unsigned char *vis_s;         /* [nf][np] its mask */
    double *Rs, *Ts, *Zs;         /* its solution [nf][9], [nf][3], [np] */
    double *Rb, *Tb;              /* the best hypothesis' cameras */
    double *Rr, *Tr, *Zr;         /* the refinement's cameras, depths [np] (0: not refined) */
    double *zeta;                 /* [np] triangulated inverse depths */
    double *fit;                  /* [np] per-track mean squared residual */
    double *worst;                /* [np] per-track largest residual distance */
    double *dist;                 /* [nf][np] residual distances of the observed entries */
    double *scratch;              /* [nf np] selection scratch */
    unsigned char *keep;          /* [np] the previous inliers */
    double needed;                /* consensus: hypotheses needed so far */
    int *complete;                /* [np] indices of the complete tracks */
    int *pick;                    /* [np] a subset / a compaction order */
    unsigned char *counted;       /* [np] 1 = seen in frame 0 and another frame */
    unsigned char *inl;           /* [np] current inliers */
    int *prefix;                  /* [np] an outlier track's consistent frames 1..prefix[p]
                                     kept in the refinement (0: none) */
    void *inner;                  /* the plain solve's or the refinement's workspace */
    size_t inner_bytes;
    int ncomplete;
} sb_tracks;

/* Solves the tracks pick[0..k-1] (all complete) with subsfm_sb_solve and the
 * options o into Rs, Ts (public layouts); rep may be NULL. */
SF_INTERNAL subsfm_status sf_sbt_solve_subset(sb_tracks *t, const int *pick, int k,
                                              const subsfm_sb_options *o, subsfm_sb_report *rep);

/* The fit of every counted track to the cameras R, T: zeta[p] by linear
 * triangulation over its observed frames (two reweighted passes), fit[p] the
 * mean squared residual distance, worst[p] the largest. */
SF_INTERNAL void sf_sbt_track_fit(sb_tracks *t, const double *R, const double *T);

/* Inlier rule (sb_robust.c, step 2 of subsfm_sb_solve_visible) on the current
 * fit: writes inl, returns the inlier count; *sigma the noise estimate.
 * `among`: the tracks the noise is estimated from (NULL: every counted one). */
SF_INTERNAL int sf_sbt_classify(sb_tracks *t, const unsigned char *among, double *sigma);

/* ss[p]: the misfit of track p with inverse depth zeta[p] under the cameras
 * R, T (public layouts, model (1)): the whitened sum of squared image
 * residuals over its observed moving frames (visible NULL: all); HUGE_VAL
 * behind a camera that observes it. */
SF_INTERNAL void sf_sbt_misfits(double *ss, const double *x, const unsigned char *visible, int nf, int np,
                                const double *R, const double *T, const double *zeta);

/* a = R x0 and b = R T for the frame-0 ray x0 = (x, y, 1): the frame-i point
 * of inverse depth w is proportional to a - w b (model (1) times w). */
SF_INTERNAL void sf_sbt_ray_and_baseline(double a[3], double b[3], const double *R, const double *T,
                                         const double x0[2]);

/* The auto mode's choice (sb_robust_keep.c): 1 when the robust answer
 * (R_in, T_in, Z_in) lowers the profile cost of the inliers inl[np] below
 * that of the all-track optimum (R_all, T_all, Z_all) by more than the 0.999
 * quantile of chi^2 with the general model's 6 (nf - 1) - 1 motion
 * parameters, in units of the inliers' residual variance; each track over its
 * observed frames (visible [nf][np], NULL: all), public layouts (any scale:
 * each depth is re-minimised). */
SF_INTERNAL int sf_sbt_robust_answer_moves(const double *x, const unsigned char *visible, int nf, int np,
                                           const unsigned char *inl, const double *R_all, const double *T_all,
                                           const double *Z_all, const double *R_in, const double *T_in,
                                           const double *Z_in);

/* The outlier test of the auto mode (sb_robust.c): 1 when the largest of the
 * per-track sums of squared residuals ss[np] is too large for the noise of
 * the others. frames[p]: observed moving frames of track p (0: not counted),
 * NULL for nf - 1 each; scratch: np + nf doubles. */
SF_INTERNAL int sf_sbt_outliers_suspected(const double *ss, const int *frames, int np, int nf,
                                          double *scratch);

/* A jumping track (a tracker that latched onto another corner at frame j) is
 * good in frames 0..j-1: for every counted outlier track, prefix[p] = the
 * largest `last` whose frames 1..last (at least 2 observed) pass the inlier
 * rule at sigma on their own triangulation (zeta[p] set to it), else 0. */
SF_INTERNAL void sf_sbt_salvage_prefixes(sb_tracks *t, const double *R, const double *T, double sigma);

/* Robust stage (steps 1-3): inl and the cameras Rs, Ts of the last inlier
 * solve, *rep of it, *hypotheses the subset solves made. */
SF_INTERNAL subsfm_status sf_sbt_robust(sb_tracks *t, subsfm_sb_report *rep, int *hypotheses,
                                        double *sigma);

/* subsfm_sb_solve and subsfm_sb_solve_visible (visible = NULL) with robust =
 * SUBSFM_SB_ROBUST_AUTO (sb_tracks.c): the default solve (sf_sb_solve_complete),
 * the outlier test on its answer, the robust stage when the test finds a
 * suspect track. o adopted (not yet checked); inliers may be NULL. */
SF_INTERNAL subsfm_status sf_sbt_solve_auto(double *R, double *T, double *Z, unsigned char *inliers,
                                            subsfm_sb_report *report, const double *x, int nf, int np,
                                            const double *R_init, const subsfm_sb_options *o,
                                            void *workspace, size_t workspace_size);

#endif
