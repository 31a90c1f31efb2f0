/*
 * subsfm.h - the one public header of subsfm, multi-frame structure from motion.
 *
 * What is not in this header is not API. Everything here is stable within a
 * major version: functions and constants are only added, structs that may grow
 * carry their own size as their first field and are only extended at the end.
 *
 * Conventions (they hold for every function below)
 * ------------------------------------------------
 * Arrays.  Every array is dense, row-major (C order) and documented with its
 *   shape, for example x[nf][np][2]: point p of frame i is x[(i*np + p)*2 + k].
 *   A C-contiguous float64 numpy array passes without a copy.
 * Calibrated camera model (paper 000, equation (1)).  Frame 0 is the reference.
 *   A point with depth Z_p in frame 0 and normalised coordinates
 *   x_p = (x_p, y_p, 1) projects into frame i as
 *       lambda x_p^i = R^i (x_p - T^i / Z_p),
 *   so X_p = Z_p x_p is the point in frame-0 coordinates, R^i rotates frame-0
 *   coordinates into frame i, and T^i is the centre of camera i in frame-0
 *   coordinates. R^0 = I and T^0 = 0. Image coordinates are normalised
 *   (K^-1 applied: focal length 1, principal point 0).
 * Projective camera model (paper 001).  Pixel coordinates u[m][n][2];
 *   lambda_ij (u_ij, 1)^T = P_i X_j with P[m][3][4] and X[4][n].
 * Units.  Angles in the error measures are degrees; pixels only where a
 *   parameter says so; T and Z share one global scale.
 * Status.  Every function that can fail returns a subsfm_status. Negative
 *   values are errors: the outputs are left untouched. Positive values are
 *   qualified successes: the outputs are fully written and the code says what
 *   to be careful about. subsfm_status_string() names every code.
 * Workspace.  Solvers never allocate. Each has a *_workspace_size() query; the
 *   caller passes a buffer of at least that many bytes, aligned to
 *   SUBSFM_WORKSPACE_ALIGNMENT bytes (what malloc returns on every common
 *   platform). A short buffer gets SUBSFM_ERR_WORKSPACE_TOO_SMALL and a
 *   misaligned one SUBSFM_ERR_WORKSPACE_MISALIGNED. The caller owns the buffer;
 *   the library keeps no pointer into it after a call returns, except a
 *   stream state, which lives in its buffer by design.
 * Threads.  No global or static mutable state: any number of threads may call
 *   any function at once, each with its own workspace.
 * Determinism.  The same input and options give the same output bits; random
 *   draws come from a seed in the options. The bits do not depend on the BLAS
 *   thread count: every product and decomposition whose result would
 *   (OpenBLAS threads gemm, dsyev, dpotrf, dormqr and dgesvd's vectors at the
 *   sizes the solvers use) is the library's own sequential code; what stays
 *   on LAPACK (dgels, dgesv, dgesvd without vectors, dgeqrf of a wide matrix)
 *   was measured thread-independent (make check-determinism: 1 vs 2 threads,
 *   every solver). They do depend on the LAPACK/BLAS build (another build may
 *   round otherwise) and the compiler. Threaded OpenBLAS still costs time:
 *   with concurrent callers, pin it to one thread (OPENBLAS_NUM_THREADS=1 or
 *   openblas_set_num_threads(1) before the first call, or link the serial
 *   libopenblas); README, Determinism and threads.
 * Documentation.  Every function's comment has one form: first what it
 *   computes (the paper's equation numbers where it has them), then one
 *   "@param name" line per parameter, saying in, out or in/out, the shape of
 *   an array (x[nf][np][2]), when it may be NULL and who owns it (every
 *   pointer is caller-owned and not kept after the call unless the line says
 *   so; inputs are never modified), then "@return" and the statuses it can
 *   return with their causes (SUBSFM_ERR_INTERNAL left out, see below), then
 *   "Cost" in the sizes. Struct fields carry their range and (default). What
 *   was measured (rates, timings, typical sizes) is in docs/, not here.
 */
#ifndef SUBSFM_H
#define SUBSFM_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* ---- Version: the single source; the Makefile reads the soname from here. -- */
#define SUBSFM_VERSION_MAJOR 0
#define SUBSFM_VERSION_MINOR 1
#define SUBSFM_VERSION_PATCH 0
/* MAJOR*10000 + MINOR*100 + PATCH, written out so that every parser reads it. */
#define SUBSFM_VERSION_NUMBER 100

/* Alignment in bytes that every workspace and state buffer must have. */
#define SUBSFM_WORKSPACE_ALIGNMENT 16

#if defined(SUBSFM_BUILDING_LIBRARY) && defined(__GNUC__)
#define SUBSFM_API __attribute__((visibility("default")))
#else
#define SUBSFM_API
#endif

/* ---- Status codes: explicit values, never renumbered or reused. ------------ */
typedef enum subsfm_status {
    SUBSFM_OK = 0,
    /* Qualified successes (> 0): outputs are fully written. */
    SUBSFM_ROTATION_ONLY = 1,      /* translation too small to measure: R valid, T and Z undetermined */
    SUBSFM_NOT_CONVERGED = 2,      /* iteration limit reached: outputs hold the best iterate */
    /* Errors (< 0): outputs are untouched. */
    SUBSFM_ERR_NULL_POINTER = -1,  /* a required pointer argument is NULL */
    SUBSFM_ERR_BAD_SIZE = -2,      /* a count (frames, points, ...) is out of range */
    SUBSFM_ERR_BAD_OPTION = -3,    /* an option value is out of range */
    SUBSFM_ERR_BAD_STRUCT_SIZE = -4, /* a struct's size field is not one this library knows */
    SUBSFM_ERR_WORKSPACE_TOO_SMALL = -5,
    SUBSFM_ERR_WORKSPACE_MISALIGNED = -6,
    SUBSFM_ERR_SIZE_OVERFLOW = -7, /* the sizes asked for do not fit in size_t */
    SUBSFM_ERR_NONFINITE = -8,     /* NaN or Inf in the input */
    SUBSFM_ERR_POINT_AT_INFINITY = -9, /* a point has zero or negative depth, or its image is at infinity */
    SUBSFM_ERR_DUPLICATE_POINTS = -10, /* two tracks are the same point */
    SUBSFM_ERR_NO_MOTION = -11,    /* the frames are identical: nothing to solve */
    SUBSFM_ERR_DEGENERATE = -12,   /* the geometry does not determine the answer */
    SUBSFM_ERR_RANK_DEFICIENT = -13, /* a matrix that must have full rank does not */
    SUBSFM_ERR_NO_CONVERGENCE = -14, /* an iteration diverged or produced no usable estimate */
    SUBSFM_ERR_LAPACK = -15,       /* a LAPACK routine reported a numerical failure */
    SUBSFM_ERR_STREAM_FULL = -16,  /* a stream already holds its capacity of frames */
    SUBSFM_ERR_STREAM_TOO_SHORT = -17, /* a stream holds too few frames for this request */
    SUBSFM_ERR_BAD_STATE = -18,    /* a state buffer was not initialised by this library or is corrupt */
    SUBSFM_ERR_INTERNAL = -19      /* a bug in subsfm: please report it */
} subsfm_status;
/* SUBSFM_ERR_INTERNAL may come from any function that returns a status (it
 * means a broken internal invariant, never a property of the input); the
 * per-function status lists below leave it out. */

/** Text naming a status code.
 *  @param status  any int (a subsfm_status or not)
 *  @return a static string, never NULL: "unknown subsfm status" for a code
 *  that is not a subsfm_status. Cost O(1). */
SUBSFM_API const char *subsfm_status_string(int status);

/** The version of the library actually linked.
 *  @return its SUBSFM_VERSION_NUMBER (MAJOR*10000 + MINOR*100 + PATCH). Cost O(1). */
SUBSFM_API int subsfm_version_number(void);

/** The version of the library actually linked, as text.
 *  @return "MAJOR.MINOR.PATCH", a static string. Cost O(1). */
SUBSFM_API const char *subsfm_version_string(void);

/* ==== eval: error measures and scene generators ============================ */
/* (section owned by src/eval) */

/** Motion types of a small-baseline window (paper 000, section 3.4). Shared by
 *  the scene generator and the solvers. */
typedef enum subsfm_motion {
    SUBSFM_MOTION_AUTO = 0,     /* solvers: detect from the singular values of HD */
    SUBSFM_MOTION_GENERAL = 1,  /* camera centres span 3-D: rank(T) = 3 */
    SUBSFM_MOTION_PLANAR = 2,   /* camera centres in a plane through frame 0: rank(T) = 2 */
    SUBSFM_MOTION_LINEAR = 3,   /* camera centres on a line through frame 0: rank(T) = 1 */
    SUBSFM_MOTION_ROTATION = 4  /* no measurable translation (solver output only) */
} subsfm_motion;

/* -- Error measures of paper 000, section 4, in degrees. They are computed
 *    from atan2 of sine and cosine parts, so they stay accurate near zero
 *    (the printed acos forms cannot resolve angles below about 1e-6 degree).
 *    Each writes its result only on SUBSFM_OK. Cost O(size of the input). */

/** Rotation error: the angle of R_true R_est^T in degrees, in [0, 180]; the
 *  paper's acos((trace(R_true R_est^T) - 1) / 2).
 *  @param err_deg  out: the angle
 *  @param R_true   in [3][3]: the true rotation
 *  @param R_est    in [3][3]: the estimate
 *  @return SUBSFM_OK, SUBSFM_ERR_NULL_POINTER, SUBSFM_ERR_NONFINITE. Cost O(1). */
SUBSFM_API subsfm_status subsfm_rotation_error(double *err_deg, const double *R_true,
                                               const double *R_est);

/** Mean rotation error (subsfm_rotation_error) over frames 1..nf-1 (frame 0
 *  is the identity in both and is not read).
 *  @param mean_deg  out: the mean angle in degrees
 *  @param R_true    in [nf][3][3]: the true rotations
 *  @param R_est     in [nf][3][3]: the estimates
 *  @param nf        frames, >= 2
 *  @return SUBSFM_OK, SUBSFM_ERR_NULL_POINTER, SUBSFM_ERR_BAD_SIZE (nf < 2),
 *  SUBSFM_ERR_NONFINITE. Cost O(nf). */
SUBSFM_API subsfm_status subsfm_rotation_error_mean(double *mean_deg, const double *R_true,
                                                    const double *R_est, int nf);

/** Angle in degrees, in [0, 180], between two vectors of length n: the
 *  paper's acos(a.b / (|a| |b|)), computed as 2 atan2(|u - v|, |u + v|) for
 *  the unit vectors u, v. Not invariant to sign: v and -v are 180 degrees
 *  apart. Any finite scale works (no overflow or underflow in the norms).
 *  @param err_deg  out: the angle
 *  @param v_true   in [n]: the true vector
 *  @param v_est    in [n]: the estimate
 *  @param n        their length, >= 1
 *  @return SUBSFM_OK, SUBSFM_ERR_NULL_POINTER, SUBSFM_ERR_BAD_SIZE (n = 0),
 *  SUBSFM_ERR_NONFINITE, SUBSFM_ERR_DEGENERATE (a zero vector). Cost O(n). */
SUBSFM_API subsfm_status subsfm_vector_angle_error(double *err_deg, const double *v_true,
                                                   const double *v_est, size_t n);

/** Translation error: the angle between the stacked translations of frames
 *  1..nf-1 (a vector of 3(nf-1) entries), which is invariant to the global
 *  scale but not to its sign.
 *  @param err_deg  out: the angle in degrees
 *  @param T_true   in [nf][3]: the true camera centres (row 0 not read)
 *  @param T_est    in [nf][3]: the estimates (row 0 not read)
 *  @param nf       frames, >= 2
 *  @return the statuses of subsfm_vector_angle_error(); nf < 2 gives
 *  SUBSFM_ERR_BAD_SIZE. Cost O(nf). */
SUBSFM_API subsfm_status subsfm_translation_error(double *err_deg, const double *T_true,
                                                  const double *T_est, int nf);

/** Depth error: the angle between the depth vectors (not sign invariant:
 *  depths of the wrong sign are a 180 degree error).
 *  @param err_deg  out: the angle in degrees
 *  @param Z_true   in [np]: the true depths
 *  @param Z_est    in [np]: the estimates
 *  @param np       points, >= 1
 *  @return the statuses of subsfm_vector_angle_error(); np < 1 gives
 *  SUBSFM_ERR_BAD_SIZE. Cost O(np). */
SUBSFM_API subsfm_status subsfm_depth_error(double *err_deg, const double *Z_true,
                                            const double *Z_est, int np);

/** Plane-normal error, invariant to the sign of either normal: the angle in
 *  [0, 90] degrees between the lines spanned by the two normals.
 *  @param err_deg  out: the angle in degrees
 *  @param n_true   in [3]: the true normal, any length > 0
 *  @param n_est    in [3]: the estimate, any length > 0
 *  @return SUBSFM_OK, SUBSFM_ERR_NULL_POINTER, SUBSFM_ERR_NONFINITE,
 *  SUBSFM_ERR_DEGENERATE (a zero vector). Cost O(1). */
SUBSFM_API subsfm_status subsfm_normal_error(double *err_deg, const double *n_true,
                                             const double *n_est);

/** Re-projection residual of a calibrated solution: the RMS distance, in
 *  normalised image units, between x[i][p] and the projection of point p under
 *  paper 000's model (1), lambda x^i = R^i (x^0_p - T^i / Z_p), over the observed
 *  entries of frames 1..nf-1 (frame 0 holds the rays). The figure
 *  subsfm_sb_report.residual reports, for any (R, T, Z), e.g. a refined one.
 *  @param rms      out: the RMS distance (written only on SUBSFM_OK)
 *  @param x        in [nf][np][2]: normalised image coordinates
 *  @param visible  in [nf][np]: 1 = observed, 0 = not (x never read then), or
 *                  NULL for every entry; frame 0 must observe every point
 *  @param R        in [nf][3][3]: rotations
 *  @param T        in [nf][3]: camera centres in frame-0 coordinates (row 0 not read)
 *  @param Z        in [np]: depths in frame 0
 *  @param nf, np   frames (>= 2) and points (>= 1)
 *  @return SUBSFM_OK, SUBSFM_ERR_NULL_POINTER, SUBSFM_ERR_BAD_SIZE (nf < 2,
 *  np < 1, no observed entry past frame 0), SUBSFM_ERR_SIZE_OVERFLOW,
 *  SUBSFM_ERR_BAD_OPTION (a mask entry not 0 or 1, or 0 in frame 0),
 *  SUBSFM_ERR_NONFINITE, SUBSFM_ERR_POINT_AT_INFINITY (Z_p <= 0, or an observed
 *  point on or behind a camera's image plane). Cost O(nf np). */
SUBSFM_API subsfm_status subsfm_reprojection_rms(double *rms, const double *x,
                                                 const unsigned char *visible, const double *R,
                                                 const double *T, const double *Z, int nf,
                                                 int np);

/** Most parameters (columns) subsfm_outliers() accepts. */
#define SUBSFM_OUTLIERS_MAX_PARAMS 64

/** The outlier rule of paper 000, section 4.1: trial t is an outlier when its
 *  error in any parameter k exceeds the mean of that parameter over all trials
 *  by `k_sigma` (the paper: 8) standard deviations (divisor ntrials).
 *  Non-finite errors count as outliers and are left out of mean and
 *  deviation. Note that with n trials no trial exceeds the mean by more than
 *  sqrt(n - 1) deviations: k_sigma = 8 can flag nothing below 66 trials.
 *  @param is_outlier  out [ntrials]: 0 or 1; may be NULL
 *  @param n_outliers  out: the number of outliers
 *  @param errors      in [ntrials][nparams]: for example one row of rotation,
 *                     translation, depth and normal error per trial
 *  @param ntrials     >= 1
 *  @param nparams     in [1, SUBSFM_OUTLIERS_MAX_PARAMS]
 *  @param k_sigma     finite, >= 0
 *  @return SUBSFM_OK, SUBSFM_ERR_NULL_POINTER, SUBSFM_ERR_BAD_SIZE,
 *  SUBSFM_ERR_SIZE_OVERFLOW, SUBSFM_ERR_BAD_OPTION (k_sigma).
 *  Cost O(ntrials nparams). */
SUBSFM_API subsfm_status subsfm_outliers(int *is_outlier, int *n_outliers, const double *errors,
                                         int ntrials, int nparams, double k_sigma);

/* -- Scene generator of paper 000, Table 1 and Fig. 2. */

/** Options of subsfm_sb_scene_generate(). Fill with subsfm_sb_scene_options_init()
 *  (defaults in parentheses: Table 1 with tau in 0.1-0.2). */
typedef struct subsfm_sb_scene_options {
    size_t struct_size;       /* sizeof(subsfm_sb_scene_options), set by init */
    int np;                   /* points, >= 1 (Table 1: 20) */
    int nf;                   /* frames including the reference, >= 2 (Table 1: 8) */
    int motion;               /* SUBSFM_MOTION_GENERAL, _PLANAR or _LINEAR (default GENERAL) */
    double fov_deg;           /* full field of view in degrees, in (0, 180) (90) */
    double depth_min;         /* depth range in units of focal length, */
    double depth_max;         /*   0 < depth_min <= depth_max (100, 400) */
    double tau_min;           /* tau = T_max / Z_min drawn uniformly in [tau_min, tau_max], */
    double tau_max;           /*   0 <= tau_min <= tau_max < 1 (0.1, 0.2) */
    double max_rotation_deg;  /* each R^i: uniform axis, angle uniform in [0, max], max
                                 in [0, 90] (10) */
    double image_size_px;     /* image width in pixels, > 0: f = (size / 2) / tan(fov / 2) (500) */
    double noise_px;          /* std of Gaussian pixel noise added to every coordinate,
                                 frame 0 included, >= 0 with noise_px / f <= 1e100 (0) */
    uint64_t seed;            /* seed of every draw (0) */
} subsfm_sb_scene_options;

/** Fills *opts with the defaults above and its struct_size.
 *  @param opts  out, caller-owned; NULL: no-op. Cost O(1). */
SUBSFM_API void subsfm_sb_scene_options_init(subsfm_sb_scene_options *opts);

/** Draws one scene with ground truth (paper 000, section 4.1).
 *  Points: depth Z_p uniform in [depth_min, depth_max], normalised x_p, y_p
 *  uniform in [-tan(fov/2), tan(fov/2)] (the truncated pyramid of Fig. 2).
 *  Translations: i.i.d. isotropic Gaussian in a subspace of dimension 3, 2 or
 *  1 for general, planar or linear motion (planar: the plane of a uniformly
 *  random unit normal; linear: a uniformly random line through frame 0), so
 *  T^1..T^{nf-1} have rank min(dim, nf - 1); then scaled so that
 *  max_i |T^i| / min_p Z_p = tau, tau uniform in [tau_min, tau_max] (tau = 0
 *  gives pure rotation). Rotations: uniform axis, angle uniform in
 *  [0, max_rotation_deg]. Images: equation (1), then noise.
 *  Every point is in front of every camera with lambda > 1e-3 in
 *  equation (1); a scene that fails this is redrawn (at most 100 times).
 *  Deterministic: the same options give the same bits. The noise has its own
 *  random stream, so the same seed with a different noise_px gives the same
 *  geometry (R, T, Z, normal, tau and noise-free x).
 *  Every output is fully written on success, untouched on error.
 *  @param x       out [nf][np][2]: normalised image coordinates, with Gaussian
 *                 noise of std noise_px / f on every coordinate
 *  @param R       out [nf][3][3]: rotations, R[0] = I
 *  @param T       out [nf][3]: camera centres in frame-0 coordinates, T[0] = 0
 *  @param Z       out [np]: true depths in frame 0
 *  @param normal  out [3]: unit normal of the plane of motion (planar; linear:
 *                 a unit vector perpendicular to the line; general: zero);
 *                 may be NULL
 *  @param tau_out out: the tau drawn; may be NULL
 *  @param opts    in: the options (sizes, motion, ranges, noise, seed);
 *                 struct_size must be sizeof(subsfm_sb_scene_options) (the
 *                 only layout so far)
 *  @return SUBSFM_OK, SUBSFM_ERR_NULL_POINTER, SUBSFM_ERR_BAD_STRUCT_SIZE,
 *  SUBSFM_ERR_BAD_SIZE (np < 1, nf < 2), SUBSFM_ERR_SIZE_OVERFLOW (x does not
 *  fit in size_t bytes), SUBSFM_ERR_BAD_OPTION (a value out of range or not
 *  finite), SUBSFM_ERR_DEGENERATE (no scene with all points in front after
 *  100 draws: only with extreme field of view and rotation).
 *  Cost O(nf np) per draw. */
SUBSFM_API subsfm_status subsfm_sb_scene_generate(double *x, double *R, double *T, double *Z,
                                                  double *normal, double *tau_out,
                                                  const subsfm_sb_scene_options *opts);

/* ==== end eval ============================================================= */



/* ==== smallbase: small-baseline calibrated SfM (paper 000) ================= */
/* (section owned by src/smallbase) */

/* Small-baseline calibrated structure from motion: Oliensis' iteration
 * (paper 000, section 2, Algorithm 1) with the paper's planar and linear
 * variants and automatic choice of the motion type (section 3.4).
 *
 * Usage:
 *     subsfm_sb_options o;  subsfm_sb_report rep;  size_t bytes;
 *     subsfm_sb_options_init(&o);            (then change what you need)
 *     subsfm_sb_report_init(&rep);
 *     subsfm_sb_workspace_size(&bytes, nf, np, &o);
 *     buf = aligned buffer of `bytes` bytes (malloc is aligned enough)
 *     st = subsfm_sb_solve(R, T, Z, &rep, x, nf, np, NULL, &o, buf, bytes);
 *
 * Scale.  T and Z share one global scale, which the images cannot fix. The
 *   outputs are normalised so that the mean of Z over the points is 1 (the
 *   rule: T and Z are divided by mean_p Z_p, over the points that are not far:
 *   see subsfm_sb_solve, Far points).
 * Sizes.  np >= SUBSFM_SB_MIN_POINTS (8: the translation-direction step of the
 *   linear methods solves a 9-unknown homogeneous system; the general method
 *   would need fewer, the common floor keeps the rule simple). nf >= 2 for
 *   linear motion, >= 3 for planar motion (two translations span the plane),
 *   >= 4 for general motion (three translations span 3-D); motion detection
 *   (SUBSFM_MOTION_AUTO) never picks a type the frame count cannot support.
 *   Every method takes time and workspace linear in np (no np x np matrix:
 *   each system is a diagonal minus low rank). Upper limits (LAPACK's int
 *   indices): np <= SUBSFM_SB_MAX_POINTS, nf <= SUBSFM_SB_MAX_FRAMES and
 *   2 np nf <= INT_MAX, beyond any of them SUBSFM_ERR_BAD_SIZE
 *   (SUBSFM_ERR_SIZE_OVERFLOW is kept for byte counts that do not fit in
 *   size_t, e.g. on a 32-bit target). Method AUTO
 *   solves planar motion (detected or forced) with HYBRID for np >= 9 (with
 *   np = 8 by LINEAR_MOTION on the two leading singular vectors).
 */
#define SUBSFM_SB_MIN_POINTS 8
#define SUBSFM_SB_MAX_POINTS 100000000
#define SUBSFM_SB_MAX_FRAMES 1000000
/* Largest np for which the default solve runs (it adds the refinements'
 * workspace, O(nf np): docs/smallbase.md, Workspace sizes); above, motion
 * AUTO takes the paper's detection path, as with select = 0. */
#define SUBSFM_SB_DEFAULT_SOLVE_MAX_POINTS 1000
/* Accuracy contract of subsfm_sb_solve: a SUBSFM_OK whose report has
 * noise_level > 0 re-projects its own input (report->residual, the RMS image
 * distance of (R, T, Z) under (1) over frames 1..nf-1) within this many times
 * report->noise_level (a correct fit gives about 1.5). Checked by make
 * check-fuzz; its known violations are listed in tests/fuzz/known/README.md. */
#define SUBSFM_SB_OK_RESIDUAL_FACTOR 4.0

/** Methods of the translation and depth step (explicit values, never reused). */
typedef enum subsfm_sb_method {
    SUBSFM_SB_METHOD_AUTO = 0,          /* the best method for the motion type: general -> GENERAL,
                                           linear -> LINEAR, planar -> HYBRID (see subsfm_sb_solve) */
    SUBSFM_SB_METHOD_GENERAL = 1,       /* Oliensis' rank-3 step (Algorithm 1, 3a-3b) + refit */
    SUBSFM_SB_METHOD_LINEAR = 2,        /* rank 1: direction and depths from the leading singular
                                           vector, then refit with T^i = m_i t */
    SUBSFM_SB_METHOD_LINEAR_MOTION = 3, /* the paper's baseline [7] (section 4, item 1): one
                                           translation direction per leading singular vector
                                           (3, 2 or 1 of them for general, planar, linear motion),
                                           refined on the flow-field error with depths and
                                           rotation eliminated; depths from all of them; the
                                           magnitudes by least squares */
    SUBSFM_SB_METHOD_SINGLE_B = 4,      /* planar (section 3.1), best single b along X, Y or Z */
    SUBSFM_SB_METHOD_MULTIPLE_B = 5,    /* planar (section 3.1, Algorithm 2) */
    SUBSFM_SB_METHOD_INTERSECTION = 6,  /* planar (section 3.2, Algorithm 3) */
    SUBSFM_SB_METHOD_HYBRID = 7         /* planar (section 3.3) */
} subsfm_sb_method;

/** Options of subsfm_sb_solve(). Fill with subsfm_sb_options_init(). */
typedef struct subsfm_sb_options {
    size_t struct_size;          /* sizeof(subsfm_sb_options), set by init */
    int motion;                  /* subsfm_motion: AUTO (default), GENERAL, PLANAR or LINEAR */
    int method;                  /* subsfm_sb_method (default AUTO). A method fixes the motion
                                    type (GENERAL: general, LINEAR: linear, planar methods:
                                    planar); LINEAR_MOTION works with any type. A method that
                                    contradicts `motion` is SUBSFM_ERR_BAD_OPTION. */
    int max_iterations;          /* outer iterations of Algorithm 1, in [1, 100000] (100) */
    double tolerance;            /* convergence: largest change of a rotation (radians), of T and
                                    of {1/Z} (relative) between iterations, > 0 (1e-9) */
    int correct_approximation;   /* 1: rescale the displacements by (1 - T_z/Z) (exact perspective,
                                    papers/README.md); 0: the paper as printed (default 1) */
    int whiten;                  /* 1: factor H D W with W = (I + 1 1^T)^(-1/2) (the noise of
                                    frame 0 is common to every column); 0: H D as printed (1) */
    int refit_steps;             /* Gauss-Newton steps on the bilinear form of (4) per
                                    iteration, in [0, 100] (1); 0: the linear step only */
    double noise_sigma;          /* image noise std in normalised units (pixels / focal length),
                                    >= 0; 0 = unknown (0). When > 0, a window whose translation
                                    is below the noise gives SUBSFM_ROTATION_ONLY, and motion
                                    detection uses it instead of estimating the noise. */
    double general_threshold;    /* detection: general when s3 > general_threshold * sigma_hat * e
                                    (see subsfm_sb_solve), > 0 (1.2) */
    double planar_threshold;     /* detection: planar when s2 > planar_threshold * sigma_hat * e,
                                    else linear, > 0 (1.5). Both defaults are read off the Table 1
                                    generator at 1 px (docs/smallbase.md). */
    int use_known_normal;        /* planar methods: 1 when known_normal holds the plane normal (0) */
    double known_normal[3];      /* the plane normal of the camera centres, any length > 0 */
    int multiple_b_count;        /* multiple-b: number m of b vectors, in [1, 16] (3) */
    double multiple_b_alpha_deg; /* multiple-b: cone angle alpha around the normal, in (0, 90) (37) */
    uint64_t seed;               /* seed of the random b's of the multiple-b method (0) */
    /* appended in 0.1.x (older callers' shorter structs get the default) */
    int planar_restarts;         /* planar methods: solves from other cone phases when the
                                    converged solution re-projects worse than 4 sigma_hat (see
                                    subsfm_sb_solve: at most 2 max_iterations in all), in
                                    [0, 32] (6); 0: none */
    /* appended in 0.1.x for the default solve (issue 11) */
    int select;                  /* motion AUTO with method AUTO: 1 (default) the default solve:
                                    a candidate of every motion type the window allows, each
                                    refined, the model chosen by its re-projection fit with a
                                    complexity penalty (see subsfm_sb_solve, Default solve);
                                    0: the paper's detection from the singular values of H D W */
    int refine_iterations;       /* default solve: step attempts of each refinement, in
                                    [0, 1000] (20); 0: the bare algebraic answers, selected by
                                    their own fits (a hard time budget) */
    /* appended in 0.1.x (robust mode, issue 13) */
    int robust;                  /* gross outlier tracks (SUBSFM_SB_ROBUST_*, see
                                    subsfm_sb_solve_visible): AUTO (2, the default) the
                                    default solve, then a test of its per-track residuals;
                                    the robust stage runs only when a track fails it, and
                                    its answer is kept only when the tracks it sets aside
                                    move the answer beyond the inliers' noise;
                                    ALWAYS (1) the robust stage on every window: consensus
                                    over small track subsets, the solve on the inliers, the
                                    refinement; OFF (0) every track is used, no test */
    int robust_hypotheses;       /* robust mode: most subset solves of the consensus, in
                                    [1, 10000] (200); fewer when the inlier fraction found
                                    makes more needless (99% confidence) */
} subsfm_sb_options;

/** What subsfm_sb_solve() found besides R, T, Z. Fill with subsfm_sb_report_init();
 *  the solver writes only the fields inside the caller's struct_size. */
typedef struct subsfm_sb_report {
    size_t struct_size;          /* sizeof(subsfm_sb_report), set by init */
    int motion;                  /* subsfm_motion used: GENERAL, PLANAR, LINEAR or ROTATION */
    int method;                  /* subsfm_sb_method used */
    int iterations;              /* outer iterations run */
    int converged;               /* 1 when the tolerance was met */
    double singular_values[3];   /* s1 >= s2 >= s3 of H D W (of H D with whiten = 0), normalised
                                    image units, at the last iteration (0 past nf - 1) */
    double residual;             /* RMS distance (normalised units) between x_p^i and the
                                    projection of the solution under (1), frames 1..nf-1;
                                    an answer of the robust stage (inliers < np): over the
                                    inlier tracks' observed entries */
    double normal[3];            /* planar: unit plane normal of the camera centres, its
                                    largest-magnitude component positive; else 0 */
    double noise_level;          /* sigma_hat used by detection (normalised units): noise_sigma,
                                    or the estimate from s4..s_{nf-1}, or 0 when neither */
    int far_points;              /* points whose inverse depth sits at the floor (far points, see
                                    subsfm_sb_solve): they share the largest Z */
    /* appended in 0.1.x for the default solve (0 on the other paths) */
    int stages;                  /* SUBSFM_SB_STAGE_* bits of the stages that ran */
    int runner_up_motion;        /* the motion type with the second-best criterion, 0 if none */
    double criterion_margin;     /* the runner-up's criterion minus the chosen's (>= 0, in
                                    units of the estimated noise variance: above ~10 the data
                                    clearly prefer the chosen model) */
    double cost_before;          /* sum over frames 0..nf-1 of the squared image residuals
                                    (normalised units) of the chosen model's best start ... */
    double cost_after;           /* ... and of its refinement (the answer returned) */
    /* appended in 0.1.x (issue 13) */
    int inliers;                 /* tracks the answer rests on: np for a plain solve; in robust
                                    mode or with a mask the tracks kept (subsfm_sb_solve_visible);
                                    with SUBSFM_SB_STAGE_SUSPECTS the tracks not suspected (the
                                    answer then rests on all np) */
    int hypotheses;              /* robust mode: consensus subset solves made (0 otherwise) */
    /* appended in 0.1.x (issue 11: the honest report) */
    double data_noise_level;     /* the noise level the answer is judged against (normalised
                                    units): the caller's noise_sigma, 0 when not given (then
                                    misfit is 0; the s4.. estimate of noise_level is 2-3x low
                                    on real windows, docs/smallbase.md) */
    int misfit;                  /* 1 when residual > SUBSFM_SB_OK_RESIDUAL_FACTOR
                                    data_noise_level: the best answer found does not fit the
                                    data to their noise; the status is then
                                    SUBSFM_NOT_CONVERGED (outputs hold that answer), never OK */
    /* appended in 0.1.x (issue 11: the answer's model beside the detected type) */
    int answer_motion;           /* the model R, T were fitted under (subsfm_motion). The
                                    default solve: `motion` is the type the criterion detects,
                                    the answer the unconstrained re-projection optimum (GENERAL;
                                    PLANAR at nf = 3, where it is the unconstrained model), or
                                    ROTATION; the other paths: equal to motion */
} subsfm_sb_report;

/* Stages of the default solve (subsfm_sb_report.stages). */
#define SUBSFM_SB_STAGE_GENERAL 1    /* the general-motion iteration ran (nf >= 4) */
#define SUBSFM_SB_STAGE_PLANAR 2     /* the planar iteration ran (nf >= 3) */
#define SUBSFM_SB_STAGE_LINEAR 4     /* the linear-motion iteration ran */
#define SUBSFM_SB_STAGE_ROTATION 8   /* the rotation-only fit (points at infinity) */
#define SUBSFM_SB_STAGE_REFINE 16    /* the candidates were refined (refine_iterations > 0) */
#define SUBSFM_SB_STAGE_WIDE 32      /* the wide-baseline start (two-view pose, resection) */
#define SUBSFM_SB_STAGE_OUTLIERS 64  /* the robust stage ran and its answer was returned
                                        (robust = ALWAYS, or AUTO when the test fired) */
#define SUBSFM_SB_STAGE_SUSPECTS 128 /* AUTO: the test fired and the robust stage ran, but
                                        the tracks it set aside did not move the answer
                                        beyond the inliers' noise: the all-track answer is
                                        returned; inliers (count and mask) mark the tracks
                                        not suspected */

/* Values of subsfm_sb_options.robust (explicit, never reused). */
#define SUBSFM_SB_ROBUST_OFF 0       /* every track used, no test */
#define SUBSFM_SB_ROBUST_ALWAYS 1    /* the robust stage on every window (SUBSFM_ERR_NO_CONVERGENCE
                                        when its answer keeps fewer than SUBSFM_SB_MIN_POINTS
                                        tracks; AUTO then returns the plain answer) */
#define SUBSFM_SB_ROBUST_AUTO 2      /* the default: the robust stage when the outlier test fires */

/** Fills *opts with the defaults given above and its struct_size.
 *  @param opts  out, caller-owned; NULL: no-op. Cost O(1). */
SUBSFM_API void subsfm_sb_options_init(subsfm_sb_options *opts);
/** Zeroes *report and sets its struct_size (pass it to subsfm_sb_solve()).
 *  @param report  out, caller-owned; NULL: no-op. Cost O(1). */
SUBSFM_API void subsfm_sb_report_init(subsfm_sb_report *report);

/** Bytes of workspace subsfm_sb_solve() needs for nf frames of np points
 *  with the options' method and motion: O(np (nf + m)) doubles on the
 *  paper's path (select = 0; m = multiple_b_count when a planar method can
 *  run: the system (10) has 10 m low-rank columns); the default solve
 *  (select = 1, np <= SUBSFM_SB_DEFAULT_SOLVE_MAX_POINTS) adds its candidates
 *  and the refinement's workspace, O(nf np + nf^2), and with robust = AUTO
 *  (the default) or ALWAYS the robust stage's O(nf np) on top (that is
 *  subsfm_sb_visible_workspace_size(): 8 x 20 with the defaults 122 432 bytes
 *  against 113 712 with robust = OFF). Typical sizes:
 *  docs/smallbase.md, "Workspace sizes"; compile-time bounds:
 *  SUBSFM_SB_WORKSPACE_MAX below.
 *  @param bytes  out: the byte count
 *  @param nf     frames, >= 2
 *  @param np     points, >= SUBSFM_SB_MIN_POINTS
 *  @param opts   in: the options of the solve (method, motion, select,
 *                multiple_b_count and robust matter); NULL for the defaults
 *  @return SUBSFM_OK, SUBSFM_ERR_NULL_POINTER (bytes), SUBSFM_ERR_BAD_STRUCT_SIZE,
 *  SUBSFM_ERR_BAD_SIZE (nf < 2, np < SUBSFM_SB_MIN_POINTS, or beyond the
 *  upper limits above), SUBSFM_ERR_BAD_OPTION, SUBSFM_ERR_SIZE_OVERFLOW (the
 *  byte count does not fit in size_t). Cost O(1). */
SUBSFM_API subsfm_status subsfm_sb_workspace_size(size_t *bytes, int nf, int np,
                                                  const subsfm_sb_options *opts);

/** Small-baseline SfM of np points tracked over nf frames (frame 0 the
 *  reference).
 *  Default solve (motion AUTO, method AUTO, select = 1, no known normal,
 *  np <= SUBSFM_SB_DEFAULT_SOLVE_MAX_POINTS): the forced solves below for each
 *  motion type the window allows (general for nf >= 4, planar for nf >= 3,
 *  linear), a rotation-only fit and, for np >= 8, a wide-baseline start (the
 *  eight-point essential matrix of the widest pair, cheirality, triangulation,
 *  the other frames resected by DLT) are the starts; each start is refined on
 *  the re-projection error (subsfm_refine_solve, refine_iterations steps:
 *  unconstrained, and in the plane for the planar model; the linear and
 *  rotation-only models by alternating point and camera steps); the model
 *  with the smallest GRIC (sum_p min(e_p / s2, 2 (2 nf - d)) + log(2 nf) d np
 *  + log(2 nf np) k: e_p the track's squared residual, d = 3 (2 for rotation
 *  only), k the model's motion parameters, s2 = noise_sigma^2 or the smallest
 *  residual variance of the fitted models) wins, a simpler model displacing a
 *  richer one only by more than log(2 nf np); its fit is returned, with Z_p the
 *  depth of the refined point. The report holds the chosen type, the runner-up
 *  and the margin, the stages, the cost before and after; noise_level is
 *  sqrt(s2). Rotation only gives SUBSFM_ROTATION_ONLY; answers whose points
 *  lie on one line within the noise give SUBSFM_ERR_DEGENERATE; when no start
 *  gives an answer, the first start's error. docs/smallbase.md derives the
 *  criterion and measures it.
 *  Forced solves (and select = 0): Algorithm 1 of paper 000 with the
 *  translation/depth step of the chosen method, iterated until (R, T, {Z})
 *  change by less than the tolerance:
 *    1. R^i from (1) given T and Z (T = 0 at the start, or R_init);
 *    2. D (2) warped to frame 0, rescaled by (1 - T_z/Z) (correct_approximation);
 *    3. the SVD of H D W (H Psi = 0, never formed; W whitens the columns);
 *    4. {Z^-1} and T from the factors by the method, then refit_steps
 *       safeguarded Gauss-Newton steps on ||H (D - Phi({Z^-1}) T) W||
 *       (general motion: once the iterates change by less than 1e-2 the
 *       refit starts from the previous iterate and steps 3-4a are skipped).
 *  Motion detection (motion = AUTO and method AUTO or LINEAR_MOTION): with
 *  sigma_hat = noise_sigma or, for nf >= 5, the RMS of s4..s_{nf-1} scaled to
 *  one entry of H D W, and e = sqrt(2np-3) + sqrt(nf-1), the motion is general
 *  when s3 > general_threshold sigma_hat e, else planar when
 *  s2 > planar_threshold sigma_hat e, else linear; it is decided on the
 *  singular values after the solver for the first guess has converged and
 *  re-run once when they disagree; a planar answer is re-checked with the
 *  linear solver (kept when its converged s2 is within the noise); and an
 *  answer whose reprojection residual exceeds 4 sigma_hat (a correct fit gives
 *  about 1.5 sigma_hat) is compared with the solutions of the other types,
 *  keeping the smallest residual (also when the detected type's solver
 *  fails). Without
 *  any noise level (nf < 5 and noise_sigma = 0) the paper's ratio rule is
 *  used: general when s3/s2 >= 0.1, linear when s2/s1 < 0.1. sigma_hat is
 *  floored at 1e-7 s1 (noise-free data). Detection rates: docs/smallbase.md.
 *  Planar motion (paper 000 section 3): AUTO uses HYBRID (with np = 8, below
 *  what the planar methods accept, LINEAR_MOTION on the two leading singular
 *  vectors). The planar methods, when asked for, need np >= 9
 *  (SUBSFM_ERR_BAD_SIZE below that) and nf >= 3; INTERSECTION
 *  solves a system of 3np unknowns (size the workspace with the method and
 *  multiple_b_count of the solve in opts). With
 *  use_known_normal the plane is fixed and only depths and in-plane
 *  translations are solved. refit_steps = 0 runs the paper's linear steps
 *  alone (no safeguard then: a rejected step would look converged).
 *  Far points. A track near the focus of expansion (the direction of travel)
 *  has almost no parallax: noise alone decides the sign of its unconstrained
 *  inverse depth. The linear methods (LINEAR, LINEAR_MOTION) therefore
 *  estimate the inverse depths constrained to 1/Z_p >= 1e-3 mean_q(1/Z_q) (a
 *  point 1000 times farther than the mean inverse depth says), once the
 *  iterates change by less than 1e-2
 *  (before, the rotations still carry errors of order tau). After any method
 *  the solution is checked: every inverse depth below twice that floor (a
 *  non-positive one included) is set to the floor and counted in
 *  report->far_points; such a point must reproject within 4 sigma_hat (4 times
 *  the solution's RMS residual without a sigma_hat) and every point must lie
 *  in front of every camera, else the solve fails with
 *  SUBSFM_ERR_POINT_AT_INFINITY (the data contradict every positive depth: a
 *  track that does not follow the rigid motion). Far points share the largest
 *  Z, 1 / (1e-3 mean_q(1/Z_q)) (about 1000 typical depths), and are left out of
 *  the mean(Z) = 1 rule; a window with a far point has a large depth error
 *  by construction (the point is put at the floor), not a larger rotation or
 *  translation error (figures: docs/smallbase.md).
 *
 *  Outputs are fully written on success and on the positive statuses,
 *  untouched on error.
 *  @param R         out [nf][3][3]: rotations, R[0] = I
 *  @param T         out [nf][3]: camera centres in frame-0 coordinates, T[0] = 0
 *  @param Z         out [np]: positive depths in frame 0; mean(Z) = 1 over the
 *                   points that are not far (T shares the scale)
 *  @param report    out: what the solve found (subsfm_sb_report_init() first);
 *                   may be NULL
 *  @param x         in [nf][np][2]: normalised image coordinates (K^-1 applied)
 *  @param nf, np    frames and points (see Sizes at the top of this section)
 *  @param R_init    in [nf][3][3]: initial rotations (a gyroscope, the previous
 *                   window) replacing the T = 0 rotation step of the first
 *                   iteration, R_init[0] ignored (frame 0 is the identity); may
 *                   be NULL; must be NULL with robust = ALWAYS (its solves start
 *                   from their own rotation steps: SUBSFM_ERR_BAD_OPTION)
 *  @param opts      in: the options; NULL for the defaults
 *  @param workspace, workspace_size  in/out: scratch of workspace_size bytes (at least
 *                   subsfm_sb_workspace_size()), aligned to
 *                   SUBSFM_WORKSPACE_ALIGNMENT; not kept after the call
 *  @return
 *    SUBSFM_OK
 *    SUBSFM_ROTATION_ONLY      the translation is not measurable: s1 of H D W at the
 *                              starting rotations (T = 0 step, or R_init) is below
 *                              2 noise_sigma e (or below 1e-10 without noise_sigma). R holds
 *                              the rotations of the T = 0 step, T = 0, Z = 1.
 *    SUBSFM_NOT_CONVERGED      max_iterations reached: the outputs hold the last iterate;
 *                              or (report->misfit = 1) the answer does not fit the data to
 *                              the caller's noise_sigma (residual above
 *                              SUBSFM_SB_OK_RESIDUAL_FACTOR noise_sigma, or 5% of the
 *                              tracks beyond the noise's 0.999 quantile): qualified
 *    SUBSFM_ERR_NULL_POINTER   R, T, Z, x or workspace NULL
 *    SUBSFM_ERR_BAD_STRUCT_SIZE opts or report with an unknown struct_size
 *    SUBSFM_ERR_BAD_SIZE       nf < 2, np < SUBSFM_SB_MIN_POINTS, or too few frames for the
 *                              forced motion type
 *    SUBSFM_ERR_BAD_OPTION     an option out of range, a method contradicting `motion`,
 *                              or R_init not rotations (or given with robust = ALWAYS)
 *    SUBSFM_ERR_WORKSPACE_TOO_SMALL, SUBSFM_ERR_WORKSPACE_MISALIGNED, SUBSFM_ERR_SIZE_OVERFLOW
 *    SUBSFM_ERR_NONFINITE      NaN or Inf in x or R_init
 *    SUBSFM_ERR_POINT_AT_INFINITY an image coordinate beyond 1e4 (a ray at 90 degrees), or a
 *                              solution with a point behind a camera or a far point whose
 *                              data contradict a far depth (see Far points)
 *    SUBSFM_ERR_DUPLICATE_POINTS two tracks start at the same frame-0 point (within 1e-12)
 *    SUBSFM_ERR_NO_MOTION      every frame equals frame 0
 *    SUBSFM_ERR_DEGENERATE, SUBSFM_ERR_RANK_DEFICIENT  the geometry does not fix the answer
 *    SUBSFM_ERR_NO_CONVERGENCE the iteration produced no usable estimate
 *    SUBSFM_ERR_LAPACK
 *  Planar motion: a converged solution that re-projects worse than 4 times the noise
 *  level (known when nf >= 5 or opts->noise_sigma > 0) is solved again from up to
 *  opts->planar_restarts (6) other phases of the cone of b's (opts->seed sets the
 *  first) and the smallest residual is kept; each restart runs at most
 *  max_iterations / 2 iterations and all of them 2 max_iterations, so such a window
 *  costs at most about three single solves (one factorization more elsewhere).
 *  Cost per iteration O(nf np) for steps 1-3 and, for the general and linear
 *  methods, O(np (nf + 20^2)) for step 4 (the depths and the Gauss-Newton step
 *  are diagonal-minus-low-rank solves: no np x np matrix); the planar methods'
 *  step O(np m^2) (their systems are diagonal minus rank 10 m at most); the
 *  default solve adds the refinements, O(refine_iterations (nf^2 np + nf^3))
 *  per model; iteration counts and timings: docs/smallbase.md. */
SUBSFM_API subsfm_status subsfm_sb_solve(double *R, double *T, double *Z, subsfm_sb_report *report,
                                         const double *x, int nf, int np, const double *R_init,
                                         const subsfm_sb_options *opts, void *workspace,
                                         size_t workspace_size);

/** Bytes of workspace subsfm_sb_solve_visible() needs (and subsfm_sb_solve()
 *  with opts->robust = ALWAYS, or AUTO (the default) where the default solve
 *  runs, whose subsfm_sb_workspace_size() returns the same):
 *  subsfm_sb_workspace_size() of the plain solve or
 *  subsfm_refine_workspace_size() (planar), whichever is larger, plus
 *  O(nf np) for the compacted tracks (typical sizes: docs/smallbase.md,
 *  "Workspace sizes"; bound: SUBSFM_SB_VISIBLE_WORKSPACE_MAX).
 *  @param bytes, nf, np, opts  as subsfm_sb_workspace_size()
 *  @return the statuses of subsfm_sb_workspace_size(). Cost O(1). */
SUBSFM_API subsfm_status subsfm_sb_visible_workspace_size(size_t *bytes, int nf, int np,
                                                          const subsfm_sb_options *opts);

/** Small-baseline SfM of tracks that need not be seen in every frame, and
 *  that may hold gross outliers (opts->robust); subsfm_sb_solve() with
 *  robust = ALWAYS or AUTO is this function with visible = NULL and
 *  inliers = NULL.
 *  Auto mode (robust = SUBSFM_SB_ROBUST_AUTO, the default), visible = NULL:
 *  the default solve (subsfm_sb_solve with robust = OFF), then a test of its
 *  answer: each track's misfit m_p (the sum of its squared image residuals
 *  over frames 1..nf-1 under (1), whitened for the frame-0 noise every frame
 *  shares: sum |e_i|^2 - |sum e_i|^2 / nf) is compared with chi^2 of its
 *  2(nf-1) residual coordinates at the scale sigma^2 = median_p(m_p) /
 *  median(chi^2); the window is suspect when the smallest tail probability
 *  is below 1e-3 / np (a clean window fires with about that chance; measured
 *  in docs/smallbase.md), or when the default solve fails with
 *  POINT_AT_INFINITY or NO_CONVERGENCE on input that passes the input checks.
 *  Not suspect: the default answer, bit for bit as with robust = OFF (inliers
 *  all 1). Suspect: the robust stage (steps 1-4 below); its answer is
 *  returned (report stages |= SUBSFM_SB_STAGE_OUTLIERS) when it rejects a
 *  track and the tracks it sets aside move the answer beyond the inliers'
 *  noise: the inliers' profile cost (each track's misfit minimised over its
 *  depth) is lower under the robust answer than under the default answer by
 *  more than the 0.999 quantile of chi^2 with the 6 (nf - 1) - 1 motion
 *  parameters, in units of the inliers' residual variance (below that bound
 *  with chance >= 0.999 when the set-aside tracks carry the inliers' noise;
 *  docs/smallbase.md "Which answer"). Otherwise the default answer, bit for
 *  bit as with robust = OFF, with stages |= SUBSFM_SB_STAGE_SUSPECTS and the
 *  mask and report.inliers marking the tracks the robust stage set aside as
 *  suspects (the answer rests on every track); when it rejects none, the
 *  default answer with every track 1. With a mask: the two-stage answer
 *  (stages 1 and 2 below, robust = OFF), then the same test on every counted
 *  track's misfit from its triangulation under those cameras (2k coordinates
 *  for k observed moving frames; cameras fitted to every track, as the
 *  test's chi^2 assumes, not stage 1's, which saw only the complete ones),
 *  the robust stage when it fires, its answer returned when it rejects a
 *  track and moves the inliers' fit beyond their noise (the rule without a
 *  mask, each track over its observed frames), else the two-stage answer
 *  (suspects marked, SUBSFM_SB_STAGE_SUSPECTS); a stage 1 of ROTATION_ONLY
 *  gets the robust stage too (its answer when it rejects a track). Where the default solve does not run (select = 0,
 *  a forced motion or method, np > SUBSFM_SB_DEFAULT_SOLVE_MAX_POINTS) there
 *  is no refined answer to test and AUTO is OFF (the workspace query then
 *  returns the plain solve's size). Cost of the test: O(nf np) and a median.
 *  Missing entries (a two-stage method, not a per-equation weighting of
 *  Algorithm 1): a track counts when frame 0 and at least one other frame
 *  observe it. Stage 1 solves (subsfm_sb_solve) on the tracks observed in
 *  every frame (at least SUBSFM_SB_MIN_POINTS of them, else
 *  SUBSFM_ERR_DEGENERATE); stage 2 triangulates the incomplete tracks from
 *  its cameras and minimises the re-projection error over every observed entry
 *  of the counted tracks (subsfm_refine_solve_visible; the planar model with
 *  the solve's normal for planar motion). Why two stages: the SVD of H D W
 *  (steps 3-4) has no closed form with holes in D; the refinement's cost
 *  is the maximum-likelihood criterion the incomplete tracks add to.
 *  Robust stage (opts->robust = ALWAYS, or AUTO when its test fires):
 *    1. consensus: up to opts->robust_hypotheses solves of random subsets of
 *       SUBSFM_SB_MIN_POINTS complete tracks (generator seeded by opts->seed),
 *       each solved on the paper's path (select = 0, at most 30 iterations);
 *       each hypothesis triangulates every counted track from its cameras and
 *       is scored by the trimmed sum of the 60% smallest per-track mean squared
 *       residuals; the count stops early once 99% confidence of one clean
 *       subset is reached for the inlier fraction found (at least 3); when
 *       the inliers of the best hypothesis cannot be solved (step 3 fails),
 *       up to 2 more consensus runs from seeds derived from opts->seed;
 *    2. classification: a track is an outlier when its largest residual
 *       distance over its observed frames exceeds sigma sqrt(2 ln(k / 1e-4))
 *       (k its observed moving frames; sigma = the median residual distance
 *       of the inliers / 1.1774, the Rayleigh median; floored at 1e-9);
 *    3. the inlier solve: subsfm_sb_solve on the complete inliers, then step 2
 *       again, repeated until the set is stable (at most 4 solves);
 *    4. refinement over the inliers with the Huber loss at 2 sigma, then
 *       step 2 once more for the reported mask; an outlier track's longest
 *       prefix of frames 0..j (at least 2 observed moving frames) that passes
 *       the rule of step 2 on its own triangulation is refined with them as
 *       an incomplete track (a tracker that jumped at frame j + 1) and stays
 *       an outlier in the mask.
 *  Without a mask and with robust = OFF the result is subsfm_sb_solve()'s
 *  followed by the refinement. Outputs are fully written on success and on
 *  the positive statuses, untouched on error.
 *  @param R, T      out: as subsfm_sb_solve() (the refined cameras)
 *  @param Z         out [np]: the refined depths of the inliers, mean 1 over
 *                   them; a track outside the inliers gets its triangulation
 *                   from the cameras when it is positive, else 0 (no depth)
 *  @param inliers   out [np]: 1 = used, 0 = an outlier or a track not counted;
 *                   may be NULL
 *  @param report    out: as subsfm_sb_solve(), with residual the RMS over the
 *                   observed moving entries of the inliers, inliers and
 *                   hypotheses set; iterations, converged and singular_values
 *                   those of the last solve; may be NULL
 *  @param x         in [nf][np][2]: normalised image coordinates (never read
 *                   where visible is 0)
 *  @param visible   in [nf][np]: 1 = observed, 0 = not; frame 0 must observe
 *                   every track (entries 0 or 1, else SUBSFM_ERR_BAD_OPTION);
 *                   NULL for every entry
 *  @param nf, np    as subsfm_sb_solve()
 *  @param R_init    in [nf][3][3]: as subsfm_sb_solve(), used only in auto
 *                   mode without a mask (the default solve starts from it);
 *                   elsewhere every solve starts from its own T = 0 rotation
 *                   step and R_init must be NULL (else SUBSFM_ERR_BAD_OPTION,
 *                   rather than ignored; so also subsfm_sb_solve() with
 *                   robust = ALWAYS)
 *  @param opts      in: the options (robust, robust_hypotheses, seed and those
 *                   of subsfm_sb_solve()); NULL for the defaults
 *  @param workspace, workspace_size  in/out: scratch of workspace_size bytes (at least
 *                   subsfm_sb_visible_workspace_size()), aligned to
 *                   SUBSFM_WORKSPACE_ALIGNMENT
 *  @return the statuses of subsfm_sb_solve() (of the stage-1 solve),
 *  SUBSFM_ERR_DEGENERATE (fewer than SUBSFM_SB_MIN_POINTS complete tracks) and
 *  SUBSFM_ERR_BAD_OPTION (R_init given where it is not used, see R_init).
 *  A failed refinement leaves the stage-1 answer (status unchanged).
 *  Cost: 3 x (robust_hypotheses solves of 8 tracks plus O(nf np) scoring
 *  each, 4 solves of np tracks) and one refinement in the worst case (measured:
 *  docs/smallbase.md); without robust mode one solve and one refinement
 *  (auto mode with a mask: and when the test fires, the robust stage and a
 *  second refinement). */
SUBSFM_API subsfm_status subsfm_sb_solve_visible(double *R, double *T, double *Z,
                                                 unsigned char *inliers, subsfm_sb_report *report,
                                                 const double *x, const unsigned char *visible,
                                                 int nf, int np, const double *R_init,
                                                 const subsfm_sb_options *opts, void *workspace,
                                                 size_t workspace_size);

/* ==== end smallbase ======================================================== */



/* ==== projective: iterative projective factorization (paper 001) =========== */
/* (section owned by src/projective)
 *
 * Recipe.  Pixel tracks u[m][n][2] of n points in m images from uncalibrated
 * cameras. The batch solver alternates (paper 001, section 4):
 *   1. the sum of projections T = (1/m) sum_i T_i (25)-(26) onto the depth-
 *      weighted image subspaces Lambda_i D_i, from the thin SVD of the 3m x n
 *      stack W of their orthonormal bases (T = W^T W / m; T is never formed);
 *   2. the reconstruction X (4 x n, orthonormal rows) from the four leading
 *      eigenvectors of T (32) and the proximity measure sigma_5(T) (29);
 *   3. the depths of every image from X (37)-(38): the smallest eigenvector of
 *      a diagonal matrix minus a rank-12 one, solved through a 12 x 12 secular
 *      equation (no n x n matrix);
 * until the depths stop changing. Cameras P_i = U_i Lambda_i X^+ (section 5.1),
 * and sigma-hat (41) estimates the image noise from the back-projection error.
 * The result is independent of affine changes of image coordinates and of the
 * order of the points; it is a projective reconstruction: P_i A^-1, A X for any
 * non-singular 4 x 4 A is the same answer.
 *
 * Depth gauge.  Each point's depths can be rescaled over all images without
 * changing the projective reconstruction. The paper iterates without fixing
 * this freedom; with noise that iteration reaches its best sigma-hat after 3-5
 * steps and then drifts along the gauge towards a degenerate minimum of
 * sigma_5 (most depths going to 0). The default therefore balances each
 * point's depths to unit rms over the images after every update, which gives
 * a true fixed point with the same sigma-hat.
 *
 * Acceleration.  The plain iteration converges linearly (about 0.47 per step
 * noise-free; much slower for slowly varying sequences). By default the
 * solver applies Anderson acceleration (depth 5) to the depth fixed-point map
 * x -> G(x) in the balanced (or kinetic) gauge: the next depths mix the last
 * steps' map values so as to minimise the residual G(x) - x in least squares.
 * Safeguard: extrapolated depths whose residual (the relative depth change of
 * the stopping rule) exceeds twice the previous step's, or that lose rank, are
 * replaced by the plain step; that costs an iteration and restarts the mix.
 * The fixed point, the stopping rule and sigma-hat are unchanged (to the
 * stopping tolerance); the iterations saved are measured in docs/projective.md
 * (Acceleration).
 *
 * Sizes.  m >= 2 images, n >= 6 points and d = 2mn - 3n - 11m + 15 > 0 (the
 * degrees of freedom of (41)); for m = 2 that is n >= 8. LAPACK's int
 * dimensions bound 12 n, 6 m and min(n, 3m)^2 (the Gram matrix of the stack:
 * min(n, 3m) <= 46340) by INT_MAX, and with acceleration (depths other than
 * RELATIVE and acceleration > 0) m n too; beyond: SUBSFM_ERR_BAD_SIZE (an
 * int-indexing limit is a count out of range, never SUBSFM_ERR_SIZE_OVERFLOW,
 * which means that the bytes do not fit size_t).
 */

/** Depth parametrisation and gauge of the depth update. Explicit values. */
typedef enum subsfm_proj_depths {
    SUBSFM_PROJ_DEPTHS_BALANCED = 0, /* relative depths, each point's depths rescaled to unit
                                        rms over the images after each update (default) */
    SUBSFM_PROJ_DEPTHS_RELATIVE = 1, /* relative depths as printed: ||Lambda_i|| = 1 per image,
                                        no gauge fixing (drifts with noise, see above) */
    SUBSFM_PROJ_DEPTHS_KINETIC = 2   /* kinetic depths (36): each point's depths divided by its
                                        depth in the first image */
} subsfm_proj_depths;

/** Most points the dual form accepts: it forms n x n matrices (M of (34) and
 *  the depth-update matrix of (40)) and eigen-decomposes them, O(n^2) memory
 *  and O(n^3) time per image and iteration. The primal form has no limit. */
#define SUBSFM_PROJ_DUAL_MAX_POINTS 1000

/** Anderson acceleration of subsfm_proj_solve(): largest and default depth. */
#define SUBSFM_PROJ_ACCEL_MAX_DEPTH 8
#define SUBSFM_PROJ_ACCEL_DEFAULT 5

/** Options of subsfm_proj_solve(). Fill with subsfm_proj_options_init(). */
typedef struct subsfm_proj_options {
    size_t struct_size;   /* sizeof(subsfm_proj_options), set by init */
    int max_iterations;   /* >= 1 (200) */
    double tolerance;     /* stop when the largest change of a depth in one iteration,
                             relative to the rms depth, is below this; in (0, 1) (1e-10) */
    int depths;           /* a subsfm_proj_depths (SUBSFM_PROJ_DEPTHS_BALANCED) */
    int dual;             /* 0: primal form; 1: dual affine-shape form (34)-(35), (40),
                             n <= SUBSFM_PROJ_DUAL_MAX_POINTS (0) */
    int acceleration;     /* Anderson acceleration of the depth fixed-point map (balanced
                             and kinetic depths; ignored for relative depths, which have no
                             fixed point): 0 off (the plain iteration), k in
                             1..SUBSFM_PROJ_ACCEL_MAX_DEPTH the number of past steps mixed
                             (SUBSFM_PROJ_ACCEL_DEFAULT, 5). Same fixed point and stopping
                             rule, far fewer iterations; see "Acceleration" above. Appended in
                             version 2 of this struct: a caller passing the older, shorter
                             struct gets the default. */
    /* Robust mode (issue 13; appended in version 3, older structs get these
     * defaults): outlier tracks found and left out. A consensus stage solves
     * `robust_subsets` random subsets of the fewest tracks the sizes allow
     * plus one (seeded by robust_seed: deterministic) for at most 50
     * iterations each, triangulates every track with each subset's cameras
     * and keeps the cameras with the least median track residual (RMS over
     * its 2m coordinates); then the tracks below robust_threshold times the
     * scale (3 x that median first, then the inliers' sigma-hat) are solved
     * again with these options, at most 4 times, until the set is stable.
     * Outputs then: P, history, info from the last inlier solve (sigma_hat on
     * the inliers, info->inliers their count), X with the outlier columns
     * triangulated by the final cameras, depths 0 for outliers. Worst case:
     * robust_subsets solves of k tracks (50 iterations) + robust_subsets m n
     * triangulations + 4 full solves. */
    int robust;                  /* 0 off (default), 1 on; not with dual */
    uint64_t robust_seed;        /* seed of the subset draws (0) */
    double robust_threshold;     /* inlier threshold in units of the scale, in [1, 100] (3) */
    int robust_subsets;          /* subsets drawn, 1..SUBSFM_PROJ_ROBUST_MAX_SUBSETS (100) */
    unsigned char *inlier_mask;  /* output: n bytes, 1 inlier / 0 outlier, written on success
                                    when not NULL (NULL); without robust mode every byte 1 */
} subsfm_proj_options;

/** Most subsets subsfm_proj_options.robust_subsets accepts. */
#define SUBSFM_PROJ_ROBUST_MAX_SUBSETS 10000

/** Fills *opts with the defaults given above and its struct_size.
 *  @param opts  out, caller-owned; NULL: no-op. Cost O(1). */
SUBSFM_API void subsfm_proj_options_init(subsfm_proj_options *opts);

/** Scalar results of a solve or of a stream. Fill with subsfm_proj_info_init()
 *  (or set struct_size to sizeof(subsfm_proj_info)) before the call; other
 *  sizes get SUBSFM_ERR_BAD_STRUCT_SIZE (later versions that append fields
 *  will keep accepting this layout and write only its fields). */
typedef struct subsfm_proj_info {
    size_t struct_size;
    int iterations;         /* reconstruction steps done (stream: in the last add_frame) */
    int converged;          /* 1 when the tolerance was met (stream: always 0) */
    double proximity;       /* sigma_5(T) (29) at the final reconstruction */
    double proximity_ratio; /* sigma_5(T) / sigma_4(T); near 1 means no 4-D structure */
    double sigma4;          /* sigma_4(T): below 1e-10 the scene is degenerate */
    double sigma_hat;       /* (41), pixels: sqrt(sum_ij |pi(P_i X_j) - u_ij|^2 / d) of the
                               returned P and X (d = 2mn - 3n - 11m + 15; 0 when d <= 0),
                               so they re-project u with an RMS of sigma_hat sqrt(d / 2mn)
                               <= sigma_hat per coordinate (checked by make check-fuzz) */
    double depth_change;    /* the last relative depth change (see tolerance) */
    int inliers;            /* tracks used: n, the inliers of the robust mode, the counted
                               tracks of subsfm_proj_solve_visible() (appended in version 2;
                               a caller passing the older struct gets the fields before) */
} subsfm_proj_info;

/** Zeroes *info and sets its struct_size.
 *  @param info  out, caller-owned; NULL: no-op. Cost O(1). */
SUBSFM_API void subsfm_proj_info_init(subsfm_proj_info *info);

/** Workspace bytes subsfm_proj_solve() needs for m images and n points:
 *  O(n m) for the primal form, growing linearly with the acceleration depth
 *  k (bound: SUBSFM_PROJ_WORKSPACE_MAX(m, n, k)); O(n^2 + m n) for the dual
 *  form. Typical sizes: docs/projective.md (Acceleration).
 *  @param bytes  out: the byte count
 *  @param m, n   images and points (see Sizes above)
 *  @param opts   in: the options of the solve (dual, depths, acceleration,
 *                robust and max_iterations matter); NULL for the defaults
 *  @return SUBSFM_OK, SUBSFM_ERR_NULL_POINTER (bytes), SUBSFM_ERR_BAD_SIZE,
 *  SUBSFM_ERR_BAD_STRUCT_SIZE, SUBSFM_ERR_BAD_OPTION, SUBSFM_ERR_SIZE_OVERFLOW.
 *  Cost O(1). */
SUBSFM_API subsfm_status subsfm_proj_workspace_size(size_t *bytes, int m, int n,
                                                    const subsfm_proj_options *opts);

/** Batch projective reconstruction of n points tracked in m images (the
 *  recipe at the top of this section). Outputs are fully written on success
 *  and on SUBSFM_NOT_CONVERGED, untouched on error.
 *  @param P        out [m][3][4]: cameras P_i = U_i Lambda_i X^T (X^+ = X^T);
 *                  may be NULL
 *  @param X        out [4][n]: the reconstruction, orthonormal rows spanning
 *                  the depth space; may be NULL
 *  @param depths   out [m][n]: the depths lambda_ij of the final update (38),
 *                  so that depths[i][j] (u_ij, 1)^T ~= P_i X_j; may be NULL
 *  @param history  out [max_iterations]: the proximity sigma_5(T) of every
 *                  reconstruction step (rejected extrapolations of the
 *                  acceleration included), entries past info->iterations left
 *                  untouched; where min(n, 3m) >= 64 the entries before the
 *                  last are a lower bound (the block iteration's Ritz value,
 *                  docs/projective.md), the last is exact; may be NULL
 *  @param info     out: iterations, convergence, proximity, sigma-hat
 *                  (required; subsfm_proj_info_init() first)
 *  @param u        in [m][n][2]: pixel coordinates
 *  @param m, n     images and points (see Sizes above)
 *  @param opts     in: the options; NULL for the defaults (opts->inlier_mask,
 *                  when set, is written: n bytes)
 *  @param work, work_size  in/out: scratch of at least
 *                  subsfm_proj_workspace_size() bytes, aligned to
 *                  SUBSFM_WORKSPACE_ALIGNMENT
 *  @return SUBSFM_OK; SUBSFM_NOT_CONVERGED (max_iterations reached: outputs
 *    hold the last iterate); SUBSFM_ERR_NULL_POINTER, SUBSFM_ERR_BAD_SIZE,
 *    SUBSFM_ERR_BAD_STRUCT_SIZE (opts or info), SUBSFM_ERR_BAD_OPTION,
 *    SUBSFM_ERR_NONFINITE, SUBSFM_ERR_DUPLICATE_POINTS (two tracks equal in every
 *    image), SUBSFM_ERR_NO_MOTION (all images identical), SUBSFM_ERR_DEGENERATE
 *    (the points of one image are collinear, or rank(T) < 4: planar scene, pure
 *    rotation, projectively equivalent images; sigma_4(T) <= 1e-10),
 *    SUBSFM_ERR_NO_CONVERGENCE (non-finite iterate or back-projection),
 *    SUBSFM_ERR_WORKSPACE_TOO_SMALL, SUBSFM_ERR_WORKSPACE_MISALIGNED,
 *    SUBSFM_ERR_SIZE_OVERFLOW, SUBSFM_ERR_LAPACK.
 *  Cost per iteration: primal O(n m min(n, m)) for the Gram matrix of the
 *    n x 3m stack and its five leading eigenpairs (no SVD), plus O(n) per
 *    image for the depth update (one 78 n product and a few 30 n inverse
 *    iteration steps, warm-started from the previous iteration), plus
 *    O(n m k^2) for the acceleration of depth k (an mn x k least-squares
 *    problem); dual O(m n^3). */
SUBSFM_API subsfm_status subsfm_proj_solve(double *P, double *X, double *depths, double *history,
                                           subsfm_proj_info *info, const double *u, int m, int n,
                                           const subsfm_proj_options *opts, void *work,
                                           size_t work_size);

/** Workspace bytes subsfm_proj_solve_visible() needs for m images and n
 *  tracks, enough for any mask: O(m n) (bound: SUBSFM_PROJ_VISIBLE_WORKSPACE_MAX).
 *  @param bytes, m, n, opts  as subsfm_proj_workspace_size()
 *  @return the statuses of subsfm_proj_workspace_size(), and
 *  SUBSFM_ERR_BAD_OPTION for the depths KINETIC, the dual form or robust
 *  mode. Cost O(1). */
SUBSFM_API subsfm_status subsfm_proj_visible_workspace_size(size_t *bytes, int m, int n,
                                                            const subsfm_proj_options *opts);

/** Batch projective reconstruction from incomplete tracks: the iterative
 *  factorization with unobserved entries weighted out (docs/projective.md,
 *  "Missing entries", derives it): for fixed depths the reconstruction is
 *  the rank-4 fit of the visible rows of every image's basis by alternating
 *  least squares (with every entry visible, a step of subspace iteration on
 *  T); the depth update (38) of each image runs on its visible rows.
 *  Which tracks count: those seen in at least 2 images; the others are left
 *  out (their X column and depths are 0). Every image must see at least 6
 *  counted tracks (else SUBSFM_ERR_DEGENERATE), and d = 2 n_obs - 3 n_used
 *  - 11 m + 15 > 0 over the counted observations (else SUBSFM_ERR_BAD_SIZE).
 *  @param P, X, history  out: as subsfm_proj_solve()
 *  @param depths   out [m][n]: as subsfm_proj_solve(), 0 where not counted
 *  @param info     out (required): proximity is the objective
 *                  sum_i |(I - P_{E_i}) Q_i|^2 / m (with every entry visible,
 *                  sum_{k >= 5} sigma_k(T) rather than sigma_5), history the
 *                  same per iteration, sigma4 and proximity_ratio 0,
 *                  sigma_hat (41) over the counted observations
 *                  (subsfm_proj_sigma_hat() of the returned P, X)
 *  @param u        in [m][n][2]: pixel coordinates, never read where visible is 0
 *                  (NaN is fine there)
 *  @param visible  in [m][n]: 1 = u[i][j] observed, 0 = not; other values:
 *                  SUBSFM_ERR_BAD_OPTION; required
 *  @param m, n     images and tracks
 *  @param opts     in: as subsfm_proj_solve(), depths BALANCED or RELATIVE,
 *                  primal only, robust = 0 (there is no robust mode with a
 *                  mask: robust = 1 is SUBSFM_ERR_BAD_OPTION); acceleration is
 *                  not applied (plain iteration); NULL for the defaults
 *  @param work, work_size  in/out: scratch of at least
 *                  subsfm_proj_visible_workspace_size() bytes, aligned
 *  @return the statuses of subsfm_proj_solve() (no DUPLICATE_POINTS /
 *  NO_MOTION checks), SUBSFM_ERR_DEGENERATE also when an image's visible
 *  points or a point's cameras do not determine the least-squares fits.
 *  Cost per iteration O(n_obs) for the fits and depth updates, plus the first
 *  iteration's O(n m min(n, m)) start. */
SUBSFM_API subsfm_status subsfm_proj_solve_visible(double *P, double *X, double *depths, double *history,
                                                   subsfm_proj_info *info, const double *u,
                                                   const unsigned char *visible, int m, int n,
                                                   const subsfm_proj_options *opts, void *work,
                                                   size_t work_size);

/* -- Recursive stream (section 4). Frames arrive one at a time; after each the
 *    depths of the latest `window` frames are updated from the current
 *    reconstruction, then the reconstruction from all frames. The whole state,
 *    scratch included, lives in one caller buffer: it carries a header (magic,
 *    layout version, sizes, checksum) so that a buffer that was not initialised
 *    by subsfm_proj_stream_init(), or was overwritten, gets
 *    SUBSFM_ERR_BAD_STATE. A call that fails leaves every byte of the state
 *    as it was (scratch included: scratch at rest is zero, so two states that
 *    hold the same frames compare equal with memcmp). The buffer holds no
 *    pointers: it may be copied (memcpy) to save a stream. */

/** Options of a stream. Fill with subsfm_proj_stream_options_init(). */
typedef struct subsfm_proj_stream_options {
    size_t struct_size;        /* sizeof(subsfm_proj_stream_options), set by init */
    int window;                /* frames whose depths are updated, >= 1 (10, as in section 5) */
    int iterations_per_frame;  /* depth/reconstruction steps after each frame, >= 1 (1, as
                                  in the paper; more bring noise-free sequences closer to
                                  the batch solution sooner) */
    int depths;                /* a subsfm_proj_depths (SUBSFM_PROJ_DEPTHS_BALANCED) */
} subsfm_proj_stream_options;

/** Fills *opts with the defaults given above and its struct_size.
 *  @param opts  out, caller-owned; NULL: no-op. Cost O(1). */
SUBSFM_API void subsfm_proj_stream_options_init(subsfm_proj_stream_options *opts);

/** Bytes of a stream state: O(n capacity) (bound: SUBSFM_PROJ_STREAM_STATE_MAX).
 *  @param bytes     out: the byte count
 *  @param n         points, >= 6
 *  @param capacity  most frames the stream will hold, >= 2
 *  @return SUBSFM_OK, SUBSFM_ERR_NULL_POINTER, SUBSFM_ERR_BAD_SIZE,
 *  SUBSFM_ERR_SIZE_OVERFLOW. Cost O(1). */
SUBSFM_API subsfm_status subsfm_proj_stream_state_size(size_t *bytes, int n, int capacity);

/** Builds an empty stream.
 *  @param state, state_size  out: the caller's buffer of at least
 *                  subsfm_proj_stream_state_size() bytes, aligned to
 *                  SUBSFM_WORKSPACE_ALIGNMENT; it holds the whole stream from
 *                  now on (the library keeps no pointer to it: every stream
 *                  call takes it again)
 *  @param n, capacity  as subsfm_proj_stream_state_size()
 *  @param opts     in: the stream options; NULL for the defaults
 *  @return SUBSFM_OK, SUBSFM_ERR_NULL_POINTER, SUBSFM_ERR_BAD_SIZE,
 *  SUBSFM_ERR_BAD_STRUCT_SIZE, SUBSFM_ERR_BAD_OPTION,
 *  SUBSFM_ERR_WORKSPACE_TOO_SMALL, SUBSFM_ERR_WORKSPACE_MISALIGNED,
 *  SUBSFM_ERR_SIZE_OVERFLOW. Cost O(n capacity) (the state is zeroed). */
SUBSFM_API subsfm_status subsfm_proj_stream_init(void *state, size_t state_size, int n,
                                                 int capacity,
                                                 const subsfm_proj_stream_options *opts);

/** Adds a frame and updates depths and reconstruction. The first frame is
 *  only stored.
 *  @param state  in/out: a stream built by subsfm_proj_stream_init()
 *  @param u      in [n][2]: the frame's pixel coordinates
 *  @param n      points: the stream's
 *  @return SUBSFM_OK;
 *  SUBSFM_ERR_NULL_POINTER, SUBSFM_ERR_BAD_STATE, SUBSFM_ERR_BAD_SIZE (n is not
 *  the stream's), SUBSFM_ERR_STREAM_FULL, SUBSFM_ERR_NONFINITE,
 *  SUBSFM_ERR_DUPLICATE_POINTS (two tracks equal in every frame held),
 *  SUBSFM_ERR_NO_MOTION (the frame equals every frame held),
 *  SUBSFM_ERR_DEGENERATE (collinear points in the frame, or rank(T) < 4 once
 *  the frames differ), SUBSFM_ERR_NO_CONVERGENCE, SUBSFM_ERR_LAPACK: on every
 *  error the frame is not added and the state's bytes are unchanged. Cost
 *  O(n k min(n, k)) for k frames held (the Gram matrix of the stack), plus
 *  O(n) per depth update: `window` of them per step and one per older frame
 *  for the result (so the cost per frame still grows with the frames held). */
SUBSFM_API subsfm_status subsfm_proj_stream_add_frame(void *state, const double *u, int n);

/** Frames a stream holds.
 *  @param frames  out: 0 .. capacity
 *  @param state   in: a stream built by subsfm_proj_stream_init()
 *  @return SUBSFM_OK, SUBSFM_ERR_NULL_POINTER, SUBSFM_ERR_BAD_STATE. Cost O(1). */
SUBSFM_API subsfm_status subsfm_proj_stream_frames(int *frames, const void *state);

/** The current result of a stream holding k >= 2 frames. As in section 5.1,
 *  the result's depths are those of step 6 for the current X: the window's
 *  own, and for the older frames (whose depths the recursion keeps frozen) a
 *  re-estimate made for the result; P and sigma-hat follow from them, so
 *  depths[i][j] (u_ij, 1) ~= P_i X_j for every frame.
 *  @param P       out [k][3][4]: cameras; may be NULL
 *  @param X       out [4][n]: the reconstruction; may be NULL
 *  @param depths  out [k][n]; may be NULL
 *  @param info    out: as subsfm_proj_solve()'s (sigma_hat 0 while
 *                 d = 2kn - 3n - 11k + 15 <= 0); may be NULL
 *  @param state   in: the stream
 *  @return SUBSFM_OK, SUBSFM_ERR_NULL_POINTER, SUBSFM_ERR_BAD_STATE,
 *  SUBSFM_ERR_BAD_STRUCT_SIZE (info), SUBSFM_ERR_STREAM_TOO_SHORT (fewer than
 *  2 frames). Cost O(n k). */
SUBSFM_API subsfm_status subsfm_proj_stream_result(double *P, double *X, double *depths,
                                                   subsfm_proj_info *info, const void *state);

/** The proximity sigma_5(T) and sigma-hat (41) recorded after each frame of
 *  a stream holding k >= 2 frames (Figs. 2 and 4 of the paper).
 *  @param proximity  out [k-1]: entry i after frame i + 2 arrived; may be NULL
 *  @param sigma_hat  out [k-1]: likewise; may be NULL
 *  @param state      in: the stream
 *  @return SUBSFM_OK, SUBSFM_ERR_NULL_POINTER, SUBSFM_ERR_BAD_STATE,
 *  SUBSFM_ERR_STREAM_TOO_SHORT. Cost O(k). */
SUBSFM_API subsfm_status subsfm_proj_stream_history(double *proximity, double *sigma_hat,
                                                    const void *state);

/* -- Scene generator of paper 001, sections 5.1 and 5.2, and the evaluation
 *    measures of Figs. 3 and 5. */

/** Options of subsfm_proj_scene_generate(). Fill with subsfm_proj_scene_options_init().
 *  Defaults are the set-up of section 5.1. */
typedef struct subsfm_proj_scene_options {
    size_t struct_size;     /* sizeof(subsfm_proj_scene_options), set by init */
    int n;                  /* points, >= 1 (15) */
    int m;                  /* images, >= 1 (10) */
    int slowly_varying;     /* 0: independent random parameters per image (5.1);
                               1: parameters varying slowly through a few random
                               Fourier coefficients (5.2) (0) */
    double box_side;        /* points uniform in a cube of this side centred at 0 (400) */
    double distance;        /* distance from the camera centre to the cube centre (2000) */
    double focal_mean, focal_std;   /* f (1000, 100) */
    double skew_mean, skew_std;     /* s in K = [gamma f, s f, x0; 0, f, y0; 0, 0, 1] (0, 0.2) */
    double aspect_mean, aspect_std; /* gamma (1, 0.2) */
    double pp_mean, pp_std;         /* x0 and y0 (0, 10), pixels */
    double step_deg;        /* slowly varying: rms rotation between images, degrees (2) */
    double noise_px;        /* std of Gaussian noise added to every coordinate (0) */
    uint64_t seed;          /* (0) */
} subsfm_proj_scene_options;

/** Fills *opts with the defaults given above (section 5.1) and its struct_size.
 *  @param opts  out, caller-owned; NULL: no-op. Cost O(1). */
SUBSFM_API void subsfm_proj_scene_options_init(subsfm_proj_scene_options *opts);

/** Draws one scene. Section 5.1: a random rotation of the object per image,
 *  camera centre at `distance` on the optical axis through the cube centre,
 *  intrinsics drawn with the given means and deviations. Section 5.2: the
 *  rotation vector and the five intrinsics are a mean plus three random
 *  Fourier harmonics over the sequence, scaled so that the rotation changes by
 *  about step_deg per image and the intrinsics by about 1% of their deviation
 *  per image (a few pixels of image motion).
 *  Outputs are fully written on success, untouched on error.
 *  @param u     out [m][n][2]: pixel coordinates with noise
 *  @param P     out [m][3][4]: the true cameras; may be NULL
 *  @param X     out [4][n]: the true points, last row 1; may be NULL
 *  @param opts  in: the options (sizes, set-up, noise, seed); required
 *  @return SUBSFM_OK, SUBSFM_ERR_NULL_POINTER, SUBSFM_ERR_BAD_STRUCT_SIZE,
 *  SUBSFM_ERR_BAD_SIZE, SUBSFM_ERR_BAD_OPTION (non-finite or negative
 *  deviations, distance <= box diagonal / 2, a real option above 1e100 in
 *  magnitude (the pixels would overflow), ...). Cost O(m n). */
SUBSFM_API subsfm_status subsfm_proj_scene_generate(double *u, double *P, double *X,
                                                    const subsfm_proj_scene_options *opts);

/** Projective-to-Euclidean fit of section 5.1: M (4 x 4) and gamma (n) with
 *  M X_hat = X_E diag(gamma) in the least-squares sense (||M||_F = 1 fixes the
 *  scale; the smallest singular vector of the linear system, solved through the
 *  normal matrix of size 16), then the RMS distance between the Euclidean
 *  points and the mapped reconstruction dehomogenised.
 *  @param rms    out: the RMS distance (units of X_E)
 *  @param M      out [4][4]: the map; may be NULL
 *  @param X_fit  out [3][n]: the mapped points; may be NULL
 *  @param X_hat  in [4][n]: the reconstruction
 *  @param X_E    in [4][n]: the true points (last row non-zero)
 *  @param n      points, >= 5
 *  @return SUBSFM_OK, SUBSFM_ERR_NULL_POINTER, SUBSFM_ERR_BAD_SIZE, SUBSFM_ERR_NONFINITE,
 *  SUBSFM_ERR_POINT_AT_INFINITY (a true point's last coordinate is 0, or a
 *  mapped point lands at infinity), SUBSFM_ERR_DEGENERATE, SUBSFM_ERR_LAPACK.
 *  Cost O(n). */
SUBSFM_API subsfm_status subsfm_proj_euclidean_fit(double *rms, double *M, double *X_fit,
                                                   const double *X_hat, const double *X_E, int n);

/** sigma-hat of paper 001, (41), in pixels, of any cameras and points: the
 *  figure subsfm_proj_info.sigma_hat reports, for any P, X (a refined pair).
 *  sqrt(F / d) with F the sum of squared distances |pi(P_i X_j) - u_ij|^2 over
 *  the observed entries of the tracks seen in at least 2 images and
 *  d = 2 n_obs - 3 n_used - 11 m + 15 (n_obs those entries, n_used those
 *  tracks; without a mask 2mn - 3n - 11m + 15), as subsfm_proj_solve() and
 *  subsfm_proj_solve_visible() count them.
 *  @param sigma_hat  out: the figure (written only on SUBSFM_OK)
 *  @param u          [m][n][2] pixel coordinates, caller-owned
 *  @param visible    [m][n] 1 = observed, 0 = not (u never read there), or NULL
 *                    for every entry
 *  @param P          [m][3][4] cameras; X [4][n] homogeneous points
 *  @return SUBSFM_OK, SUBSFM_ERR_NULL_POINTER, SUBSFM_ERR_BAD_SIZE (m < 2,
 *  n < 1, d <= 0), SUBSFM_ERR_SIZE_OVERFLOW, SUBSFM_ERR_BAD_OPTION (a mask
 *  entry not 0 or 1), SUBSFM_ERR_NONFINITE (P, X or an observed u),
 *  SUBSFM_ERR_POINT_AT_INFINITY (an observed point whose image is at
 *  infinity). Cost O(m n). */
SUBSFM_API subsfm_status subsfm_proj_sigma_hat(double *sigma_hat, const double *u,
                                               const unsigned char *visible, const double *P,
                                               const double *X, int m, int n);

/** Workspace bytes subsfm_proj_triangulate_visible() needs: O(m + n)
 *  (14 m + 5 n doubles and the 4 x 4 eigen-solver's few).
 *  @return SUBSFM_OK, SUBSFM_ERR_NULL_POINTER, SUBSFM_ERR_BAD_SIZE (m < 2,
 *  n < 1, m > 10^5, n > 10^8, m n > 2 10^9), SUBSFM_ERR_SIZE_OVERFLOW. Cost O(1). */
SUBSFM_API subsfm_status subsfm_proj_triangulate_workspace_size(size_t *bytes, int m, int n);

/** Optimal triangulation with the cameras fixed: for every track seen in at
 *  least 2 images, the point of least re-projection error sum |pi(P_i X_j) -
 *  u_ij|^2 over its observations (docs/projective.md, "The whole dinosaur").
 *  Two views: the global optimum (Hartley and Sturm's degree-6 polynomial,
 *  valid for any projective cameras). More views: the least cost reached by
 *  Levenberg-Marquardt on the track's cost from X_start (if given), from the
 *  linear (DLT) point and from the two-view optima of pairs of its views (all
 *  pairs up to 45, else each view with its neighbour and with the view half
 *  the track away); so the result's cost is never above X_start's.
 *  Outputs are fully written on success, untouched on error.
 *  @param X           out [4][n]: unit-norm homogeneous points; 0 for tracks
 *                     seen in fewer than 2 images
 *  @param track_cost  out [n] or NULL: each track's sum of squared errors
 *                     (pixels^2) at X, 0 for the tracks left out
 *  @param u           in [m][n][2]: pixels, never read where visible is 0
 *  @param visible     in [m][n]: 1 observed, 0 not; NULL: every entry
 *  @param P           in [m][3][4]: the cameras
 *  @param X_start     in [4][n] or NULL: a start for every track
 *  @param work, work_size  in/out: scratch of at least
 *                     subsfm_proj_triangulate_workspace_size() bytes, aligned
 *  @return SUBSFM_OK, SUBSFM_ERR_NULL_POINTER, SUBSFM_ERR_BAD_SIZE,
 *  SUBSFM_ERR_BAD_OPTION (a mask entry not 0 or 1), SUBSFM_ERR_NONFINITE (P,
 *  X_start or an observed u), SUBSFM_ERR_POINT_AT_INFINITY (a track with no
 *  admissible point: every start projects onto the line at infinity of one
 *  of its images), SUBSFM_ERR_WORKSPACE_TOO_SMALL,
 *  SUBSFM_ERR_WORKSPACE_MISALIGNED, SUBSFM_ERR_SIZE_OVERFLOW.
 *  Cost O(sum_j s_j k_j) for tracks of k_j views and s_j <= 47 starts (each a
 *  few Levenberg-Marquardt steps of O(k_j)), plus O(m n) mask reads. */
SUBSFM_API subsfm_status subsfm_proj_triangulate_visible(double *X, double *track_cost,
                                                         const double *u,
                                                         const unsigned char *visible,
                                                         const double *P, const double *X_start,
                                                         int m, int n, void *work,
                                                         size_t work_size);

/** The projective invariant of section 5.1: the projective map taking the
 *  first five points to (1,0,0,0), (0,1,0,0), (0,0,1,0), (0,0,0,1),
 *  (1,1,1,1), applied to point 6: x6 / z6.
 *  @param invariant  out: x6 / z6
 *  @param X          in [4][n]: homogeneous points (the first six are read)
 *  @param n          points, >= 6
 *  @return SUBSFM_OK, SUBSFM_ERR_NULL_POINTER, SUBSFM_ERR_BAD_SIZE, SUBSFM_ERR_NONFINITE,
 *  SUBSFM_ERR_DEGENERATE (four of the first five points coplanar, or z6 = 0),
 *  SUBSFM_ERR_LAPACK. Cost O(1). */
SUBSFM_API subsfm_status subsfm_proj_invariant(double *invariant, const double *X, int n);

/* ==== end projective ======================================================= */



/* ==== refine: re-projection error minimisation ============================= */
/* (section owned by src/refine)
 *
 * Levenberg-Marquardt over the cameras and points, with analytic Jacobians,
 * the point blocks eliminated by the Schur complement and the reduced camera
 * system solved by Cholesky. The arrays are dense [frames][points]; with
 * subsfm_refine_solve_visible() a mask says which calibrated observations
 * were made (tracks that drop out), else every point is seen in every frame. Both solvers start from whatever values the caller gives
 * (any solver's output, or the ground truth for the papers' "optimal"
 * baseline) and only ever accept steps that lower the cost, so the result is
 * never worse than the start.
 *
 * Calibrated problem (paper 000, section 4, item 2): minimise
 *     F = sum_i sum_p rho(|| pi(R^i (X_p - T^i)) - x_p^i ||^2),  pi(v) = (v_1, v_2) / v_3,
 * over R^1..R^{nf-1} (updated as R <- exp([w]_x) R), T^1..T^{nf-1} and the 3-D
 * points X_p in frame-0 coordinates; frame 0 (R^0 = I, T^0 = 0) is included in
 * the sum, as in the paper, and is held fixed. Gauge of the global scale: the
 * translation coordinate of largest magnitude in the start values (over all
 * frames and axes; with the planar option, the in-plane coordinate of largest
 * magnitude) is held at its start value, so the result has the scale of the
 * start. The output depths are Z_p = (X_p)_3.
 * Planar option: T^i = a^i_1 u_1 + a^i_2 u_2 with (u_1, u_2, n) an orthonormal
 *   frame; the normal n is a parameter (two degrees of freedom) and every
 *   camera centre stays in the plane through the centre of frame 0.
 *
 * Projective problem (paper 001): minimise the same sum, in pixels, of
 *     rho(|| pi(P_i X_j) - u_ij ||^2)
 * over the cameras P_i and the homogeneous points X_j. Gauge: each P_i and X_j
 * moves on the sphere of its start norm (the result keeps the norms of the
 * start); P_0 is held fixed, and the remaining 4 degrees of freedom of the
 * projective ambiguity are fixed by keeping the step of P_1 orthogonal to the
 * directions e e_k^T, e = P_1 C_0 the image of the centre of camera 0 (the
 * epipole), so the reduced camera system has exactly 11 m - 15 unknowns.
 *
 * Robust loss, applied to each observation's squared residual s = ||r||^2
 * with the scale c (pixels):
 *     none:   rho(s) = s
 *     Huber:  rho(s) = s for s <= c^2, 2 c sqrt(s) - c^2 beyond
 *     Cauchy: rho(s) = c^2 log(1 + s / c^2)
 * The normal equations are weighted by rho'(s) (iteratively reweighted
 * least squares); a step is accepted only if the true robust cost drops.
 *
 * Units. The result does not depend on the units of the start: the solvers
 * work on T and X (calibrated) or on each P_i and X_j (projective) divided by
 * a power of two that brings its largest entry into [0.5, 1), and multiply
 * back at the end (a start scaled by a power of two gives the same bits,
 * scaled). Rules both solvers share:
 *   - an observed coordinate beyond 1e100 in magnitude (its squared residual
 *     could overflow) is SUBSFM_ERR_NONFINITE, like NaN and Inf;
 *   - a result that does not fit a double in the units of the start (a
 *     start near DBL_MAX: a calibrated T or X that grows past it, a
 *     projective P_i or X_j whose norm exceeds it) is SUBSFM_ERR_NONFINITE,
 *     the outputs untouched;
 *   - a robust loss whose squared scale c^2 (calibrated: c = loss_scale_px /
 *     focal_px, projective: c = loss_scale_px) is not a normal double (c
 *     outside about 1.5e-154 .. 1.3e154) is SUBSFM_ERR_BAD_OPTION;
 *   - tracks equal in every observation count once: if the distinct tracks
 *     give fewer residuals than they have unknowns (for example all tracks
 *     identical) the data fix nothing: SUBSFM_ERR_DEGENERATE. A duplicated
 *     track in an otherwise well-posed problem is accepted (it weighs twice);
 *   - the reduced camera system has at most 46340 unknowns (LAPACK indexes
 *     its square with an int): calibrated nf <= 7724 (planar 9268),
 *     projective m <= 4214, else SUBSFM_ERR_BAD_SIZE. */

/** Robust losses of the refinement. */
typedef enum subsfm_refine_loss {
    SUBSFM_LOSS_NONE = 0,
    SUBSFM_LOSS_HUBER = 1,
    SUBSFM_LOSS_CAUCHY = 2
} subsfm_refine_loss;

/** Why the refinement stopped (subsfm_refine_report.termination). */
typedef enum subsfm_refine_stop {
    SUBSFM_REFINE_STOP_COST = 1,       /* relative cost decrease below function_tolerance */
    SUBSFM_REFINE_STOP_STEP = 2,       /* relative step below step_tolerance */
    SUBSFM_REFINE_STOP_GRADIENT = 3,   /* gradient below gradient_tolerance, or zero cost */
    SUBSFM_REFINE_STOP_NO_DECREASE = 4,/* no step lowers the cost at any damping: a numerical minimum */
    SUBSFM_REFINE_STOP_MAX_ITERATIONS = 5,
    SUBSFM_REFINE_STOP_UNCERTAINTY = 6 /* calibrated, no loss: the step left is below
                                          uncertainty_tolerance standard errors */
} subsfm_refine_stop;

/** Options of both refinements. Fill with subsfm_refine_options_init(). */
typedef struct subsfm_refine_options {
    size_t struct_size;        /* sizeof(subsfm_refine_options), set by init */
    int max_iterations;        /* step attempts (accepted or not), >= 0 (100) */
    double function_tolerance; /* stop when an accepted step lowers the cost by less than
                                  this fraction of it, or a rejected step's predicted and
                                  actual changes are both at most this fraction (a
                                  converged start), >= 0 (1e-12) */
    double step_tolerance;     /* stop when the largest relative change of a parameter block
                                  is <= tol: a rotation's angle (rad), |dT| / max |T|,
                                  |dX_p| / |X_p|, |dP_i| / |P_i|, |dX_j| / |X_j|, >= 0 (1e-12) */
    double gradient_tolerance; /* stop when every column of the (weighted) Jacobian makes
                                  an angle with the residual whose cosine is <= tol, >= 0 (1e-12) */
    int loss;                  /* subsfm_refine_loss (SUBSFM_LOSS_NONE) */
    double loss_scale_px;      /* scale c of the robust loss in pixels, > 0 (1) */
    double focal_px;           /* calibrated only: pixels per normalised unit, used to
                                  convert loss_scale_px, > 0 (1; the Table 1 scenes: 250) */
    int planar;                /* calibrated only: 1 keeps the camera centres in a plane (0) */
    double initial_damping;    /* mu of the first step, relative to diag(J^T J), > 0 (1e-4) */
    double uncertainty_tolerance; /* calibrated problem without a robust loss: stop after an
                                  accepted step whose predicted decrease is at most tol^2
                                  sigma^2 (sigma^2 = cost / (residuals - unknowns)): the
                                  Gauss-Newton step left is then at most tol standard
                                  errors of the estimate long in its covariance sigma^2
                                  (J^T J)^{-1}, so every unknown is within about tol of its
                                  standard error of the exact minimum (docs/refine.md,
                                  "Statistical stop"); 0: off, the exact minimum to the
                                  tolerances above; ignored by the projective refinement;
                                  >= 0 (0.1). Appended (issue 12): a caller built with
                                  the shorter struct gets the default */
} subsfm_refine_options;

/** Fills *opts with the defaults given above and its struct_size.
 *  @param opts  out, caller-owned; NULL: no-op. Cost O(1). */
SUBSFM_API void subsfm_refine_options_init(subsfm_refine_options *opts);

/** What a refinement did. Fill struct_size with subsfm_refine_report_init();
 *  the solvers write only the fields that fit in struct_size. */
typedef struct subsfm_refine_report {
    size_t struct_size;   /* sizeof(subsfm_refine_report), set by init */
    double initial_cost;  /* the robust cost sum rho(s) at the start (units: those of the
                                 residuals squared: normalised for calibrated, pixels^2
                                 for projective) */
    double final_cost;    /* the same at the result (<= initial_cost) */
    int iterations;       /* step attempts made */
    int accepted;         /* steps accepted */
    int termination;      /* subsfm_refine_stop */
} subsfm_refine_report;

/** Zeroes *report and sets its struct_size.
 *  @param report  out, caller-owned; NULL: no-op. Cost O(1). */
SUBSFM_API void subsfm_refine_report_init(subsfm_refine_report *report);

/** Bytes of workspace subsfm_refine_solve() needs: about 30 nf np + 40 np +
 *  54 nf^2 + 330 nf doubles (planar 34 nf np + 40 np + 60 nf^2 + 330 nf):
 *  linear in np (bound: SUBSFM_REFINE_WORKSPACE_MAX; typical sizes:
 *  docs/refine.md).
 *  @param size  out: the byte count
 *  @param nf    frames, >= 2
 *  @param np    points, >= 1
 *  @param opts  in: the options (only `planar` and the validity of the others
 *               matter); NULL for the defaults
 *  @return SUBSFM_OK, SUBSFM_ERR_NULL_POINTER (size), SUBSFM_ERR_BAD_STRUCT_SIZE,
 *  SUBSFM_ERR_BAD_OPTION (also the robust scale: top of this section),
 *  SUBSFM_ERR_BAD_SIZE (nf < 2, np < 1, or fewer
 *  residuals 2 nf np than unknowns 6 (nf - 1) - 1 + 3 np, planar
 *  5 (nf - 1) + 1 + 3 np; nf > 7724, planar 9268; np > 10^8 or 2 nf np > 2 10^9,
 *  the int indexing), SUBSFM_ERR_SIZE_OVERFLOW (the byte count does not fit in
 *  size_t).
 *  Cost O(1). */
SUBSFM_API subsfm_status subsfm_refine_workspace_size(size_t *size, int nf, int np,
                                                      const subsfm_refine_options *opts);

/** Calibrated refinement (see the top of this section). Outputs are fully
 *  written on success, untouched on error; they may not alias the inputs.
 *  @param R_out, T_out  out [nf][3][3], [nf][3]: the refined cameras
 *  @param Z_out         out [np]: the depths (X_p)_3
 *  @param X_out         out [np][3]: the points in frame-0 coordinates; may be NULL
 *  @param normal_out    out [3]: the unit plane normal (planar option); may be NULL
 *  @param report        out: what the refinement did; may be NULL
 *  @param cost_history  out [max_iterations + 1]: entry 0 the initial cost,
 *                       entry k the cost after attempt k (entries past
 *                       report->iterations are not written); may be NULL
 *  @param x             in [nf][np][2]: normalised image coordinates, frame 0 included
 *  @param R, T          in [nf][3][3], [nf][3]: the start cameras; R[0] and T[0]
 *                       are ignored (taken as I and 0); each R^i is projected to
 *                       the nearest rotation
 *  @param Z             in [np]: start depths, X_p = Z_p (x_p^0, y_p^0, 1);
 *                       ignored when X is given
 *  @param X             in [np][3]: start points; may be NULL (then Z is required)
 *  @param normal        in [3]: start plane normal (planar option); may be NULL:
 *                       then the direction of least spread of T^1..T^{nf-1}; the
 *                       start centres are projected onto the plane through T^0 = 0
 *  @param nf, np        frames and points (as subsfm_refine_workspace_size())
 *  @param opts          in: the options; NULL for the defaults
 *  @param workspace, workspace_size  in/out: scratch of at least
 *                       subsfm_refine_workspace_size() bytes, aligned to
 *                       SUBSFM_WORKSPACE_ALIGNMENT
 *  @return SUBSFM_OK (a tolerance was met or no step lowers the cost),
 *  SUBSFM_NOT_CONVERGED (max_iterations reached; outputs hold the best
 *  iterate), SUBSFM_ERR_NULL_POINTER, SUBSFM_ERR_BAD_STRUCT_SIZE (opts or
 *  report), SUBSFM_ERR_BAD_SIZE, SUBSFM_ERR_BAD_OPTION,
 *  SUBSFM_ERR_WORKSPACE_TOO_SMALL, SUBSFM_ERR_WORKSPACE_MISALIGNED,
 *  SUBSFM_ERR_SIZE_OVERFLOW, SUBSFM_ERR_NONFINITE (NaN or Inf in the input, or an
 *  observation beyond 1e100), SUBSFM_ERR_POINT_AT_INFINITY
 *  (a start point not in front of every camera), SUBSFM_ERR_DEGENERATE (all
 *  start translations zero: no scale to fix; a zero normal; too few distinct
 *  tracks, top of this section),
 *  SUBSFM_ERR_LAPACK. Cost per iteration O(nf^2 np + c^3) with c = 6 nf - 7
 *  the camera unknowns (the Schur complement point by point over the pairs of
 *  frames that see it): linear in np. */
SUBSFM_API subsfm_status subsfm_refine_solve(double *R_out, double *T_out, double *Z_out,
                                             double *X_out, double *normal_out,
                                             subsfm_refine_report *report, double *cost_history,
                                             const double *x, const double *R, const double *T,
                                             const double *Z, const double *X,
                                             const double *normal, int nf, int np,
                                             const subsfm_refine_options *opts, void *workspace,
                                             size_t workspace_size);

/** Calibrated refinement with missing observations: subsfm_refine_solve()
 *  (same arguments, outputs, statuses and workspace: subsfm_refine_workspace_size())
 *  over the observations the mask marks, the others contributing nothing (residual
 *  and Jacobian zero, weight 0 in the normal equations; the cost, cost_history and
 *  report sum over the observed entries only). subsfm_refine_solve() is this
 *  function with visible = NULL, bit for bit.
 *  @param visible  in [nf][np]: 1 = x[i][p] observed, 0 = not; NULL: every
 *                  entry observed. The mask has the layout of x without its
 *                  last axis (one byte per observation, the shape a track
 *                  table has) rather than a list of observations, so that x
 *                  keeps the dense layout of subsfm_refine_solve().
 *  @param (the others)  as subsfm_refine_solve()
 *  x[i][p] of an unobserved entry is never read (it may be NaN or garbage), and an
 *  unobserved point may lie behind that camera (at the start and at the result).
 *  Rules (points are parameterised in frame 0, so frame 0 holds their rays):
 *    - every entry of frame 0 is 1 and every entry is 0 or 1, else
 *      SUBSFM_ERR_BAD_OPTION;
 *    - every point is observed in at least one frame i >= 1, and every frame
 *      i >= 1 observes at least 3 points (6 residuals for its 6 pose unknowns),
 *      else SUBSFM_ERR_DEGENERATE;
 *    - the observed residuals 2 n_obs are at least the unknowns (as for
 *      subsfm_refine_workspace_size() with n_obs in place of nf np), else
 *      SUBSFM_ERR_BAD_SIZE.
 *  The rules are necessary, not sufficient (a frame's only 3 points on a line):
 *  a singular system is handled as by subsfm_refine_solve() (damping).
 *  @return the statuses of subsfm_refine_solve() with the causes above.
 *  Cost: that of subsfm_refine_solve() plus O(nf np) for the mask checks. */
SUBSFM_API subsfm_status subsfm_refine_solve_visible(double *R_out, double *T_out, double *Z_out,
                                                     double *X_out, double *normal_out,
                                                     subsfm_refine_report *report,
                                                     double *cost_history, const double *x,
                                                     const unsigned char *visible,
                                                     const double *R, const double *T,
                                                     const double *Z, const double *X,
                                                     const double *normal, int nf, int np,
                                                     const subsfm_refine_options *opts,
                                                     void *workspace, size_t workspace_size);

/** Bytes of workspace subsfm_refine_projective_solve() needs: about
 *  42 m n + 52 n + 193 m^2 + 700 m doubles (bound:
 *  SUBSFM_REFINE_PROJECTIVE_WORKSPACE_MAX).
 *  @param size  out: the byte count
 *  @param m     images, >= 2
 *  @param n     points, >= 1
 *  @param opts  in: the options (validated as by the solver); NULL for the defaults
 *  @return SUBSFM_OK, SUBSFM_ERR_NULL_POINTER,
 *  SUBSFM_ERR_BAD_STRUCT_SIZE, SUBSFM_ERR_BAD_OPTION (the options are
 *  validated as by the solver), SUBSFM_ERR_BAD_SIZE (m < 2, n < 1, or fewer
 *  residuals 2 m n than unknowns 11 m - 15 + 3 n; m > 4214; n > 10^8 or
 *  2 m n > 2 10^9, the int indexing), SUBSFM_ERR_SIZE_OVERFLOW (the byte count
 *  does not fit in size_t). Cost O(1). */
SUBSFM_API subsfm_status subsfm_refine_projective_workspace_size(size_t *size, int m, int n,
                                                                 const subsfm_refine_options *opts);

/** Projective refinement (see the top of this section), residuals in pixels.
 *  Outputs are fully written on success, untouched on error.
 *  @param P_out         out [m][3][4]: the refined cameras, P_out[0] = P[0]
 *  @param X_out         out [4][n]: the refined homogeneous points
 *  @param report, cost_history  out: as for subsfm_refine_solve(); may be NULL
 *  @param u             in [m][n][2]: pixel coordinates
 *  @param P             in [m][3][4]: the start cameras
 *  @param X             in [4][n]: the start homogeneous points
 *  @param m, n          images and points
 *  @param opts          in: loss, loss_scale_px, the tolerances, initial_damping
 *                       (focal_px and planar are ignored); NULL for the defaults
 *  @param workspace, workspace_size  in/out: scratch of at least
 *                       subsfm_refine_projective_workspace_size() bytes, aligned
 *  @return SUBSFM_OK, SUBSFM_NOT_CONVERGED, SUBSFM_ERR_NULL_POINTER,
 *  SUBSFM_ERR_BAD_STRUCT_SIZE, SUBSFM_ERR_BAD_SIZE, SUBSFM_ERR_BAD_OPTION,
 *  SUBSFM_ERR_WORKSPACE_TOO_SMALL, SUBSFM_ERR_WORKSPACE_MISALIGNED,
 *  SUBSFM_ERR_SIZE_OVERFLOW, SUBSFM_ERR_NONFINITE (as for subsfm_refine_solve()),
 *  SUBSFM_ERR_POINT_AT_INFINITY
 *  (a start point projects to infinity in some image), SUBSFM_ERR_DEGENERATE
 *  (P_0 of rank < 3, cameras 0 and 1 with one centre, a zero P_i or X_j, too
 *  few distinct tracks),
 *  SUBSFM_ERR_LAPACK. Cost per iteration O(m^2 n + c^3), c = 11 m - 15. */
SUBSFM_API subsfm_status subsfm_refine_projective_solve(double *P_out, double *X_out,
                                                        subsfm_refine_report *report,
                                                        double *cost_history, const double *u,
                                                        const double *P, const double *X, int m,
                                                        int n, const subsfm_refine_options *opts,
                                                        void *workspace, size_t workspace_size);

/** Bytes of workspace subsfm_refine_projective_solve_visible() needs for a
 *  mask: about 42 n_obs + 52 n + 193 m^2 + 700 m doubles for the n_obs
 *  observations it marks (typical sizes: docs/refine.md). The dense query's
 *  size is always enough for any mask of the same m, n.
 *  @param size     out: the byte count
 *  @param visible  in [m][n]: the mask of the solve; NULL: every entry
 *                  observed (then the same as subsfm_refine_projective_workspace_size())
 *  @param m, n, opts  as subsfm_refine_projective_workspace_size()
 *  @return the statuses of subsfm_refine_projective_workspace_size(), and
 *  SUBSFM_ERR_BAD_OPTION for a mask entry other than 0 or 1. Cost O(m n)
 *  (the mask is read). */
SUBSFM_API subsfm_status subsfm_refine_projective_visible_workspace_size(
    size_t *size, const unsigned char *visible, int m, int n, const subsfm_refine_options *opts);

/** Projective refinement with missing observations: subsfm_refine_projective_solve()
 *  (same arguments, outputs and statuses) over the observations the mask
 *  marks, the others contributing nothing (the cost, cost_history and report
 *  sum over the observed entries only). subsfm_refine_projective_solve() is
 *  this function with visible = NULL, bit for bit.
 *  @param visible  in [m][n]: 1 = u[i][j] observed, 0 = not; NULL: every
 *                  entry observed
 *  @param (the others)  as subsfm_refine_projective_solve(); the workspace of
 *                  subsfm_refine_projective_visible_workspace_size() for this
 *                  mask (or the dense query)
 *  u[i][j] of an unobserved entry is never read (it may be NaN or garbage), and
 *  an unobserved point may project to infinity in that image.
 *  Rules (P_0 and the 4 directions of P_1 fix the gauge, so every image counts):
 *    - every entry is 0 or 1, else SUBSFM_ERR_BAD_OPTION;
 *    - every point is observed in at least 2 images, and every image i >= 1
 *      observes at least 6 points (12 residuals for its 11 degrees of freedom),
 *      else SUBSFM_ERR_DEGENERATE;
 *    - the observed residuals 2 n_obs are at least the unknowns
 *      11 m - 15 + 3 n, else SUBSFM_ERR_BAD_SIZE.
 *  The rules are necessary, not sufficient (images whose tracks form two sets
 *  that share no point): a singular system is handled by the damping.
 *  @return the statuses of subsfm_refine_projective_solve() with the causes
 *  above. Cost per iteration O(sum_j n_j^2 + n_obs + m^3),
 *  n_j the images that see point j: linear in the observations for tracks of
 *  bounded length, plus O(m n) byte reads of the mask per solve. */
SUBSFM_API subsfm_status subsfm_refine_projective_solve_visible(
    double *P_out, double *X_out, subsfm_refine_report *report, double *cost_history,
    const double *u, const unsigned char *visible, const double *P, const double *X, int m,
    int n, const subsfm_refine_options *opts, void *workspace, size_t workspace_size);

/** Workspace bytes subsfm_proj_reconstruct_visible() needs for this mask:
 *  O(m n) (the tracks with the images reordered, the masks) plus the largest
 *  of the masked factorization's, the masked refinement's and the
 *  triangulation's workspaces.
 *  @param bytes    out: the byte count
 *  @param visible  in [m][n]: the mask of the solve (NULL: every entry)
 *  @return SUBSFM_OK, SUBSFM_ERR_NULL_POINTER, SUBSFM_ERR_BAD_SIZE (as
 *  subsfm_proj_visible_workspace_size() and
 *  subsfm_refine_projective_workspace_size()), SUBSFM_ERR_BAD_OPTION (a mask
 *  entry not 0 or 1), SUBSFM_ERR_SIZE_OVERFLOW. Cost O(m n). */
SUBSFM_API subsfm_status subsfm_proj_reconstruct_visible_workspace_size(size_t *bytes,
                                                                        const unsigned char *visible,
                                                                        int m, int n);

/** The library's chain for incomplete tracks: projective cameras and points
 *  from the tracks alone, at the re-projection optimum of every track seen
 *  in at least 2 images (docs/projective.md, "The whole dinosaur", derives
 *  and measures it). Stages: the masked factorization
 *  (subsfm_proj_solve_visible, 100 iterations) of the tracks seen in >= 3
 *  images (all tracks when an image would keep fewer than 6 of them); every
 *  track triangulated optimally (subsfm_proj_triangulate_visible); a masked
 *  refinement with Cauchy's loss at 2.0256 times the median observation
 *  error, and the triangulation again; then rounds of least-squares
 *  refinement (subsfm_refine_projective_solve_visible), each in another
 *  gauge (a different image held fixed, the frame whitened) and followed by
 *  the optimal triangulation, until the cost falls by less than 1e-6 of
 *  itself in 2 rounds in a row (at most 12 rounds). Outputs are fully
 *  written on SUBSFM_OK and SUBSFM_NOT_CONVERGED, untouched on error.
 *  @param P        out [m][3][4]: unit-norm cameras (any projective frame)
 *  @param X        out [4][n]: unit-norm points, 0 for tracks seen once or never
 *  @param report   out or NULL: initial_cost (after the first triangulation)
 *                  and final_cost (pixels^2, sums over the observed entries),
 *                  iterations and accepted steps summed over the refinements,
 *                  termination SUBSFM_REFINE_STOP_COST (the cost stalled) or
 *                  SUBSFM_REFINE_STOP_MAX_ITERATIONS (12 rounds)
 *  @param u        in [m][n][2]: pixels, never read where visible is 0
 *  @param visible  in [m][n]: 1 observed, 0 not; required. The masks the
 *                  stages accept: every image must see at least 6 tracks seen
 *                  in >= 2 images, and d > 0 (subsfm_proj_solve_visible())
 *  @param opts     in: the refinements' tolerances and max_iterations (loss
 *                  and scale are the chain's own); NULL: the defaults with
 *                  500 iterations per refinement
 *  @param work, work_size  in/out: scratch of at least
 *                  subsfm_proj_reconstruct_visible_workspace_size() bytes for
 *                  this mask, aligned
 *  @return SUBSFM_OK; SUBSFM_NOT_CONVERGED (12 rounds without the cost
 *  settling: outputs hold the last); SUBSFM_ERR_NULL_POINTER,
 *  SUBSFM_ERR_BAD_STRUCT_SIZE, SUBSFM_ERR_BAD_OPTION, SUBSFM_ERR_BAD_SIZE,
 *  SUBSFM_ERR_NONFINITE, SUBSFM_ERR_DEGENERATE, SUBSFM_ERR_POINT_AT_INFINITY,
 *  SUBSFM_ERR_WORKSPACE_TOO_SMALL, SUBSFM_ERR_WORKSPACE_MISALIGNED,
 *  SUBSFM_ERR_SIZE_OVERFLOW, SUBSFM_ERR_LAPACK and the other statuses of the
 *  stages. Cost: the factorization's, then up to 13 refinements and 14
 *  triangulations of every track. */
SUBSFM_API subsfm_status subsfm_proj_reconstruct_visible(double *P, double *X,
                                                         subsfm_refine_report *report,
                                                         const double *u,
                                                         const unsigned char *visible, int m,
                                                         int n, const subsfm_refine_options *opts,
                                                         void *work, size_t work_size);

/* Both solvers validate every argument and the whole input before they
 * write anything; cost_history is written as the iterations proceed, so
 * only an error from inside an iteration (SUBSFM_ERR_LAPACK, which the
 * solvers' small QR and eigen-decompositions do not produce in practice)
 * or a result beyond DBL_MAX (SUBSFM_ERR_NONFINITE, above) can leave it
 * written, with every other output untouched. */

/* ==== end refine =========================================================== */

/* ==== workspace bounds at compile time ===================================== */
/* (section owned by the firmware build: tests/c/test_workspace.c)
 *
 * Upper bounds, in bytes, of what each *_workspace_size() / state-size query
 * returns, as integer constant expressions: a firmware build can declare
 *     static unsigned char ws[SUBSFM_SB_WORKSPACE_MAX(8, 20)]
 *         __attribute__((aligned(SUBSFM_WORKSPACE_ALIGNMENT)));
 * for its fixed window (examples/firmware_window.c) and still pass
 * sizeof ws as the workspace size. The query is the exact figure; these
 * bounds hold for every option set the name says, on every platform and
 * LAPACK build (the library's LAPACK workspace lengths are its own closed
 * forms, not LAPACK's lwork answers). Each is derived, not fitted: the sum of
 * its layout function's carves, one SUBSFM_WS_* term per region rounded up to
 * SUBSFM_WORKSPACE_ALIGNMENT as the arena does (docs/workspace.md names the
 * layout function and region of every term); tests/c/test_workspace.c checks
 * bound >= query over a grid of sizes and every method on x86-64, i386,
 * armhf and arm64, and bound <= 1.25 x the largest query. Arguments
 * are evaluated more than once and must be constants for a static array;
 * the products are size_t (a 32-bit size_t wraps above 4 GiB, where no
 * static array fits anyway). README "Firmware" tabulates typical windows.
 * The small-baseline bounds are compact polynomial forms (below). */

/* Small baseline (src/smallbase; docs/workspace.md, "Small baseline" and
 * "Compact form"). Each layout's per-carve sum is written as a polynomial in
 * P = np, N = nf - 1, K = min(2 np, nf - 1), R = SUBSFM_WS_REDZONE and
 * M = multiple_b_count, every carve's padding at its largest; a region sized
 * by a maximum of layouts is the largest of at most 8 polynomials (beyond,
 * two are merged into their coefficient-wise maximum, >= both). So each
 * SUBSFM_WS_SBB_* is an upper bound at every size, derived, not fitted; the
 * text is printed by scripts/workspace_bounds.py (--check finds a stale copy)
 * and is not edited by hand. */
#define SUBSFM_WS_SB_NP(np) ((size_t)(np))
#define SUBSFM_WS_SB_N(nf) ((size_t)(nf) - 1)
#define SUBSFM_WS_SB_K(nf, np) SUBSFM_WS_MIN(2 * SUBSFM_WS_SB_NP(np), SUBSFM_WS_SB_N(nf))
/* -- generated by scripts/workspace_bounds.py: begin */
#define SUBSFM_WS_SBB_NONPLANAR(P, N, K, R) SUBSFM_WS_MAX(SUBSFM_WS_MAX(SUBSFM_WS_MAX((K * (16 * P + 8 * N) + P * (40 * N + 404) + 552 * N + 30 * R + 11059), (K * (16 * K + 16 * P + 16 * N + 16) + P * (56 * N + 236) + 824 * N + 30 * R + 547)), SUBSFM_WS_MAX((K * (16 * P + 8 * N) + P * (40 * N + 524) + N * (48 * N + 1296) + 30 * R + 7371), (K * (16 * P + 8 * N + 24) + P * (56 * N + 252) + 552 * N + 30 * R + 547))), SUBSFM_WS_MAX(SUBSFM_WS_MAX((K * (16 * K + 16 * P + 8 * N + 808) + P * (56 * N + 236) + 552 * N + 30 * R + 547), (K * (16 * P + 8 * N) + P * (40 * N + 524) + N * (144 * N + 1152) + 30 * R + 7227)), SUBSFM_WS_MAX((K * (16 * P + 8 * N) + P * (40 * N + 524) + N * (144 * N + 912) + 30 * R + 7947), (K * (16 * P + 8 * N) + P * (40 * N + 236) + 552 * N + 30 * R + 34595))))
#define SUBSFM_WS_SBB_PLANAR_M(P, N, K, R, M) SUBSFM_WS_MAX(SUBSFM_WS_MAX(SUBSFM_WS_MAX(SUBSFM_WS_MAX((K * (16 * P + 8 * N) + P * (40 * N + 1100) + 664 * N + M * (1600 * M + 800) + 55 * R + 6340), (K * (16 * P + 8 * N) + P * (40 * N + 524) + N * (96 * N + 1648) + 30 * R + 9116)), SUBSFM_WS_MAX((K * (16 * P + 8 * N) + P * (40 * N + 1100) + 664 * N + 4560 * M + 55 * R + 7780), (K * (16 * P + 8 * N) + P * (40 * N + 1100) + 664 * N + M * (800 * M + 6080) + 55 * R + 2020))), SUBSFM_WS_MAX(SUBSFM_WS_MAX((K * (16 * P + 8 * N) + P * (40 * N + 1100) + 664 * N + M * (1600 * M + 3520) + 55 * R + 1444), (K * (16 * P + 8 * N) + P * (40 * N + 1100) + 664 * N + M * (800 * M + 3360) + 55 * R + 9940)), SUBSFM_WS_MAX((K * (16 * P + 8 * N) + P * (40 * N + 80 * M + 956) + 664 * N + 6080 * M + 55 * R + 7780), (K * (16 * P + 8 * N) + P * (40 * N + 80 * M + 956) + 664 * N + M * (800 * M + 1840) + 55 * R + 12676)))), SUBSFM_WS_MAX(SUBSFM_WS_MAX(SUBSFM_WS_MAX((K * (16 * P + 8 * N) + P * (40 * N + 80 * M + 956) + 664 * N + M * (800 * M + 4880) + 55 * R + 6772), (K * (16 * P + 8 * N) + P * (40 * N + 80 * M + 956) + 664 * N + M * (1600 * M + 800) + 55 * R + 6340)), SUBSFM_WS_MAX((K * (16 * P + 8 * N) + P * (40 * N + 1484) + 552 * N + 160 * M + 55 * R + 12515), (K * (16 * P + 8 * N) + P * (40 * N + 1476) + 664 * N + 160 * M + 49 * R + 12676))), SUBSFM_WS_MAX(SUBSFM_WS_MAX((K * (16 * K + 16 * P + 16 * N + 808) + P * (56 * N + 252) + 936 * N + 30 * R + 708), (K * (16 * P + 8 * N) + P * (40 * N + 524) + N * (144 * N + 1264) + 30 * R + 8540)), SUBSFM_WS_MAX((K * (16 * P + 8 * N) + P * (40 * N + 80 * M + 956) + 664 * N + M * (1600 * M + 3520) + 55 * R + 1444), (K * (16 * P + 8 * N) + P * (40 * N + 236) + 664 * N + 30 * R + 34756)))))
#define SUBSFM_WS_SBB_PAPER(P, N, K, R) SUBSFM_WS_MAX(SUBSFM_WS_MAX(SUBSFM_WS_MAX((K * (16 * P + 8 * N) + P * (40 * N + 524) + N * (96 * N + 1648) + 30 * R + 9116), (K * (16 * P + 8 * N) + P * (40 * N + 236) + 552 * N + 30 * R + 34595)), SUBSFM_WS_MAX((K * (16 * P + 8 * N) + P * (40 * N + 1196) + 552 * N + 55 * R + 25955), (K * (16 * P + 8 * N) + P * (40 * N + 1188) + 664 * N + 49 * R + 26116))), SUBSFM_WS_MAX(SUBSFM_WS_MAX((K * (16 * P + 8 * N) + P * (40 * N + 228) + 664 * N + 24 * R + 34756), (K * (16 * K + 16 * P + 16 * N + 808) + P * (56 * N + 252) + 936 * N + 30 * R + 708)), SUBSFM_WS_MAX((K * (16 * P + 8 * N) + P * (40 * N + 524) + N * (144 * N + 1264) + 30 * R + 8540), (K * (16 * P + 8 * N) + P * (40 * N + 1484) + 664 * N + 55 * R + 12676))))
#define SUBSFM_WS_SBB_PLAIN_SMALL(P, N, K, R) SUBSFM_WS_MAX(SUBSFM_WS_MAX(SUBSFM_WS_MAX((K * (16 * P + 8 * N) + P * (40 * N + 1484) + 664 * N + 55 * R + 12676), (K * (16 * P + 8 * N) + P * (40 * N + 484) + 1416 * N + 61 * R + 40130)), SUBSFM_WS_MAX((K * (16 * P + 8 * N) + P * (40 * N + 1444) + 1416 * N + 86 * R + 31490), (K * (16 * P + 8 * N) + P * (40 * N + 1436) + 1528 * N + 80 * R + 31651))), SUBSFM_WS_MAX(SUBSFM_WS_MAX((K * (16 * P + 8 * N) + P * (40 * N + 476) + 1528 * N + 55 * R + 40291), (K * (16 * K + 16 * P + 16 * N + 808) + P * (56 * N + 500) + 1800 * N + 61 * R + 6243)), SUBSFM_WS_MAX((P * (268 * N + 816) + N * (456 * N + 5004) + 66 * R + 9011), (K * (16 * P + 8 * N) + P * (40 * N + 772) + N * (144 * N + 2512) + 61 * R + 14651))))
#define SUBSFM_WS_SBB_VISIBLE_SMALL(P, N, K, R) SUBSFM_WS_MAX(SUBSFM_WS_MAX(SUBSFM_WS_MAX((K * (16 * P + 8 * N) + P * (73 * N + 1572) + 952 * N + 77 * R + 13187), (K * (16 * P + 8 * N) + P * (73 * N + 572) + 1704 * N + 83 * R + 40641)), SUBSFM_WS_MAX((K * (16 * P + 8 * N) + P * (73 * N + 1532) + 1704 * N + 108 * R + 32001), (K * (16 * P + 8 * N) + P * (73 * N + 1524) + 1816 * N + 102 * R + 32162))), SUBSFM_WS_MAX(SUBSFM_WS_MAX((K * (16 * P + 8 * N) + P * (73 * N + 564) + 1816 * N + 77 * R + 40802), (K * (16 * K + 16 * P + 16 * N + 808) + P * (89 * N + 588) + 2088 * N + 83 * R + 6754)), SUBSFM_WS_MAX((P * (301 * N + 904) + N * (456 * N + 5292) + 88 * R + 9522), (K * (16 * P + 8 * N) + P * (73 * N + 860) + N * (144 * N + 2800) + 83 * R + 15162))))
#define SUBSFM_WS_SBB_VISIBLE_LARGE(P, N, K, R) SUBSFM_WS_MAX(SUBSFM_WS_MAX(SUBSFM_WS_MAX((K * (16 * P + 8 * N) + P * (73 * N + 324) + 840 * N + 52 * R + 35106), (K * (16 * P + 8 * N) + P * (73 * N + 1284) + 840 * N + 77 * R + 26466)), SUBSFM_WS_MAX((K * (16 * P + 8 * N) + P * (73 * N + 1276) + 952 * N + 71 * R + 26627), (K * (16 * P + 8 * N) + P * (73 * N + 316) + 952 * N + 46 * R + 35267))), SUBSFM_WS_MAX(SUBSFM_WS_MAX((K * (16 * K + 16 * P + 16 * N + 808) + P * (89 * N + 340) + 1224 * N + 52 * R + 1219), (K * (16 * P + 8 * N) + P * (73 * N + 1572) + 952 * N + 77 * R + 13187)), SUBSFM_WS_MAX((P * (301 * N + 656) + N * (456 * N + 4428) + 57 * R + 3987), (K * (16 * P + 8 * N) + P * (73 * N + 612) + N * (144 * N + 1936) + 52 * R + 9627))))
/* -- generated by scripts/workspace_bounds.py: end */

/* subsfm_sb_solve() with methods GENERAL, LINEAR or LINEAR_MOTION, or motion
 * GENERAL or LINEAR (no planar method can run): O(np nf). */
#define SUBSFM_SB_WORKSPACE_MAX_NONPLANAR(nf, np) SUBSFM_WS_SBB_NONPLANAR(SUBSFM_WS_SB_NP(np), SUBSFM_WS_SB_N(nf), SUBSFM_WS_SB_K(nf, np), SUBSFM_WS_REDZONE)
/* The planar methods (SINGLE_B .. HYBRID, INTERSECTION included, and AUTO
 * with planar motion possible) with multiple_b_count = m: O(np (nf + m))
 * (the system (10) has 10 m low-rank columns); the _PLANAR form for m <= 3
 * (the default). */
#define SUBSFM_SB_WORKSPACE_MAX_PLANAR_M(nf, np, m) SUBSFM_WS_SBB_PLANAR_M(SUBSFM_WS_SB_NP(np), SUBSFM_WS_SB_N(nf), SUBSFM_WS_SB_K(nf, np), SUBSFM_WS_REDZONE, (size_t)(m))
#define SUBSFM_SB_WORKSPACE_MAX_PLANAR(nf, np) SUBSFM_WS_SBB_PAPER(SUBSFM_WS_SB_NP(np), SUBSFM_WS_SB_N(nf), SUBSFM_WS_SB_K(nf, np), SUBSFM_WS_REDZONE)
/* subsfm_sb_solve() with select = 0 (the paper's path), any other options and
 * multiple_b_count <= 3 (the default; more b's: SUBSFM_SB_WORKSPACE_MAX_PLANAR_M). */
#define SUBSFM_SB_WORKSPACE_MAX_PAPER(nf, np) SUBSFM_SB_WORKSPACE_MAX_PLANAR(nf, np)
/* subsfm_sb_solve() with robust = SUBSFM_SB_ROBUST_OFF, any other options
 * and multiple_b_count <= 3 (the default solve for np <=
 * SUBSFM_SB_DEFAULT_SOLVE_MAX_POINTS: its candidates, then one sub-workspace
 * for the forced solves and the refinement; the paper's path otherwise). */
#define SUBSFM_SB_WORKSPACE_MAX_PLAIN(nf, np) ((np) <= SUBSFM_SB_DEFAULT_SOLVE_MAX_POINTS ? SUBSFM_WS_SBB_PLAIN_SMALL(SUBSFM_WS_SB_NP(np), SUBSFM_WS_SB_N(nf), SUBSFM_WS_SB_K(nf, np), SUBSFM_WS_REDZONE) : SUBSFM_WS_SBB_PAPER(SUBSFM_WS_SB_NP(np), SUBSFM_WS_SB_N(nf), SUBSFM_WS_SB_K(nf, np), SUBSFM_WS_REDZONE))
/* subsfm_sb_solve_visible() and subsfm_sb_solve() with robust = ALWAYS or
 * AUTO (the default), any options, multiple_b_count <= 3 (sb_tracks.c
 * tracks_layout: the compacted tracks and their mask, the stages' cameras,
 * depths and flags around the plain solve's or the refinement's workspace,
 * the larger: up to SUBSFM_SB_DEFAULT_SOLVE_MAX_POINTS the default solve's
 * holds the refinement's), O(nf np). */
#define SUBSFM_SB_VISIBLE_WORKSPACE_MAX(nf, np) ((np) <= SUBSFM_SB_DEFAULT_SOLVE_MAX_POINTS ? SUBSFM_WS_SBB_VISIBLE_SMALL(SUBSFM_WS_SB_NP(np), SUBSFM_WS_SB_N(nf), SUBSFM_WS_SB_K(nf, np), SUBSFM_WS_REDZONE) : SUBSFM_WS_SBB_VISIBLE_LARGE(SUBSFM_WS_SB_NP(np), SUBSFM_WS_SB_N(nf), SUBSFM_WS_SB_K(nf, np), SUBSFM_WS_REDZONE))
/* subsfm_sb_solve() with robust = AUTO (the default) or OFF, any other
 * options and multiple_b_count <= 3: AUTO needs the visible solve's workspace
 * where the default solve runs (np <= SUBSFM_SB_DEFAULT_SOLVE_MAX_POINTS),
 * the plain one elsewhere (robust = ALWAYS: SUBSFM_SB_VISIBLE_WORKSPACE_MAX). */
#define SUBSFM_SB_WORKSPACE_MAX(nf, np) ((np) <= SUBSFM_SB_DEFAULT_SOLVE_MAX_POINTS ? SUBSFM_WS_SBB_VISIBLE_SMALL(SUBSFM_WS_SB_NP(np), SUBSFM_WS_SB_N(nf), SUBSFM_WS_SB_K(nf, np), SUBSFM_WS_REDZONE) : SUBSFM_WS_SBB_PAPER(SUBSFM_WS_SB_NP(np), SUBSFM_WS_SB_N(nf), SUBSFM_WS_SB_K(nf, np), SUBSFM_WS_REDZONE))

/* -- the pieces: one term per sf_arena carve, rounded up as the arena does
 * (docs/workspace.md gives the layout functions term by term) -------------- */
#define SUBSFM_WS_ALIGN(bytes) (((size_t)(bytes) + (size_t)(SUBSFM_WORKSPACE_ALIGNMENT - 1)) / (size_t)SUBSFM_WORKSPACE_ALIGNMENT * (size_t)SUBSFM_WORKSPACE_ALIGNMENT)
/* an AddressSanitizer build of the library (make check-asan) puts a 32-byte
 * redzone after every carve; the bounds follow when the caller is compiled
 * the same way */
#if defined(SUBSFM_ASAN) || defined(__SANITIZE_ADDRESS__)
#define SUBSFM_WS_REDZONE ((size_t)32)
#else
#define SUBSFM_WS_REDZONE ((size_t)0)
#endif
#define SUBSFM_WS_CARVE(bytes) (SUBSFM_WS_ALIGN(bytes) + SUBSFM_WS_REDZONE)
#define SUBSFM_WS_D(count) SUBSFM_WS_CARVE((size_t)(count) * sizeof(double))
#define SUBSFM_WS_I(count) SUBSFM_WS_CARVE((size_t)(count) * sizeof(int))
#define SUBSFM_WS_Z(count) SUBSFM_WS_CARVE((size_t)(count) * sizeof(size_t))
#define SUBSFM_WS_MAX(a, b) ((a) > (b) ? (a) : (b))
#define SUBSFM_WS_MIN(a, b) ((a) < (b) ? (a) : (b))
#define SUBSFM_WS_MN(m, n) ((size_t)(m) * (size_t)(n))

/* projective: the depth update's scratch (proj_depth.c, sf_proj_depth_layout):
 * G n x 12, h n, v n x 3, core/dlr.c's M 12 x 12, ev 12 and 12 x 12 eigensolver 34 * 12 */
#define SUBSFM_WS_PROJ_DEPTH(n) (SUBSFM_WS_D(12 * (size_t)(n)) + SUBSFM_WS_D(n) + SUBSFM_WS_D(3 * (size_t)(n)) + SUBSFM_WS_D(144) + SUBSFM_WS_D(12) + SUBSFM_WS_D(408))
/* the Gram matrix of the n x c stack's smaller side k = min(n, c)
 * (proj_gram.c, sf_proj_gram_layout): G k x k, 5 values, Z k x 5, C 4 c,
 * the eigensolver's 38 k doubles and 10 k ints, isuppz 10 */
#define SUBSFM_WS_PROJ_GRAM_K(k, c) (SUBSFM_WS_D((size_t)(k) * (size_t)(k)) + SUBSFM_WS_D(5) + SUBSFM_WS_D(5 * (size_t)(k)) + SUBSFM_WS_D(4 * (size_t)(c)) + SUBSFM_WS_D(38 * (size_t)(k)) + SUBSFM_WS_I(10 * (size_t)(k)) + SUBSFM_WS_I(10))
#define SUBSFM_WS_PROJ_GRAM(n, c) SUBSFM_WS_PROJ_GRAM_K(SUBSFM_WS_MIN((size_t)(n), (size_t)(c)), c)
/* the batch solve's block iteration: Q, Y (n x 5), Z, X (c x 5), from min(n, c) = 64 (proj_gram.c) */
#define SUBSFM_WS_PROJ_BLOCK(n, c) (SUBSFM_WS_MIN((size_t)(n), (size_t)(c)) >= 64 ? 2 * SUBSFM_WS_D(5 * (size_t)(n)) + 2 * SUBSFM_WS_D(5 * (size_t)(c)) : 0)
/* both forms of subsfm_proj_solve (proj_solve.c, solve_layout_compute): B and
 * Wt 3 m n, lam and lam_new m n, E 4 n, hist `it` (max_iterations), Pw 12 m,
 * idx n ints, the depth scratch, mu m */
#define SUBSFM_WS_PROJ_COMMON(m, n, it) (2 * SUBSFM_WS_D(3 * SUBSFM_WS_MN(m, n)) + 2 * SUBSFM_WS_D(SUBSFM_WS_MN(m, n)) + SUBSFM_WS_D(4 * (size_t)(n)) + SUBSFM_WS_D(it) + SUBSFM_WS_D(12 * (size_t)(m)) + SUBSFM_WS_I(n) + SUBSFM_WS_PROJ_DEPTH(n) + SUBSFM_WS_D(m))
/* Anderson acceleration of depth k > 0 (core/anderson.c, sf_anderson_layout
 * with the normal-equation solver; then proj_solve.c's x_prev): rings f and g
 * of (k + 1) m n, x_prev m n */
#define SUBSFM_WS_PROJ_ACCEL(m, n, k) ((k) > 0 ? 2 * SUBSFM_WS_D(SUBSFM_WS_MN(m, n) * ((size_t)(k) + 1)) + SUBSFM_WS_D(SUBSFM_WS_MN(m, n)) : (size_t)0)
/* robust = 1 (proj_robust.c, robust_layout_compute, the total rounded up to
 * 64): u_sub 2 m n, P_hyp and P_best 12 m, X_sub 4 n, dep_sub m n, r n,
 * order and pick n ints each, two n-byte flag arrays */
#define SUBSFM_WS_PROJ_ROBUST(m, n) ((SUBSFM_WS_D(2 * SUBSFM_WS_MN(m, n)) + 2 * SUBSFM_WS_D(12 * (size_t)(m)) + SUBSFM_WS_D(4 * (size_t)(n)) + SUBSFM_WS_D(SUBSFM_WS_MN(m, n)) + SUBSFM_WS_D(n) + 2 * SUBSFM_WS_I(n) + 2 * SUBSFM_WS_CARVE(n) + 63) / 64 * 64)

/* subsfm_proj_solve(), primal form, acceleration depth k (0: off; the
 * default is SUBSFM_PROJ_ACCEL_DEFAULT), any depths, robust or not,
 * max_iterations <= it: the stack's Gram matrix and a 1-double LAPACK slot
 * besides the common part. The _MAX form: max_iterations <= 200 (the
 * default). */
#define SUBSFM_PROJ_WORKSPACE_MAX_ITER(m, n, k, it) (SUBSFM_WS_PROJ_COMMON(m, n, it) + SUBSFM_WS_PROJ_GRAM(n, 3 * (size_t)(m)) + SUBSFM_WS_PROJ_BLOCK(n, 3 * (size_t)(m)) + SUBSFM_WS_D(1) + SUBSFM_WS_PROJ_ACCEL(m, n, k) + SUBSFM_WS_PROJ_ROBUST(m, n))
#define SUBSFM_PROJ_WORKSPACE_MAX(m, n, k) SUBSFM_PROJ_WORKSPACE_MAX_ITER(m, n, k, 200)
/* subsfm_proj_solve(), dual form (n <= SUBSFM_PROJ_DUAL_MAX_POINTS),
 * acceleration depth k, max_iterations <= it: three n x n matrices, n
 * eigenvalues, the n x n eigensolver's 34 n. The 2-argument form: any
 * depth (k = SUBSFM_PROJ_ACCEL_MAX_DEPTH), max_iterations <= 200. */
#define SUBSFM_PROJ_DUAL_WORKSPACE_MAX_ITER(m, n, k, it) (SUBSFM_WS_PROJ_COMMON(m, n, it) + 3 * SUBSFM_WS_D(SUBSFM_WS_MN(n, n)) + SUBSFM_WS_D(n) + SUBSFM_WS_D(34 * (size_t)(n)) + SUBSFM_WS_PROJ_ACCEL(m, n, k))
#define SUBSFM_PROJ_DUAL_WORKSPACE_MAX(m, n) SUBSFM_PROJ_DUAL_WORKSPACE_MAX_ITER(m, n, SUBSFM_PROJ_ACCEL_MAX_DEPTH, 200)
/* subsfm_proj_stream_state_size() for n points and `capacity` frames c
 * (proj_stream.c, stream_layout_compute): the 104-byte header, u 2 c n, B and
 * Wt 3 c n, lam, lam_out, lam_new, lam_prev, lam_eval c n, E and E_new 4 n,
 * P and P_new 12 c, trace 2 c, mu, mu_out, mu_new, mu_out_new c, idx n ints,
 * the depth scratch, the Gram matrix of min(n, 3 c) (its C 12 c). */
#define SUBSFM_PROJ_STREAM_STATE_MAX(n, capacity) (SUBSFM_WS_CARVE(104) + SUBSFM_WS_D(2 * SUBSFM_WS_MN(capacity, n)) + 2 * SUBSFM_WS_D(3 * SUBSFM_WS_MN(capacity, n)) + 5 * SUBSFM_WS_D(SUBSFM_WS_MN(capacity, n)) + 2 * SUBSFM_WS_D(4 * (size_t)(n)) + 2 * SUBSFM_WS_D(12 * (size_t)(capacity)) + SUBSFM_WS_D(2 * (size_t)(capacity)) + 4 * SUBSFM_WS_D(capacity) + SUBSFM_WS_I(n) + SUBSFM_WS_PROJ_DEPTH(n) + SUBSFM_WS_PROJ_GRAM(n, 3 * (size_t)(capacity)))
/* subsfm_proj_visible_workspace_size(), any acceleration depth and mask,
 * max_iterations <= it (proj_visible.c, visible_layout_compute): index lists
 * m + 1, 3 x m n, n + 1 ints, uv 2 m n, Bu, Q, Wt 3 m n, lam and lam_new m n,
 * E and Fi 4 n, A and Pw 12 m, mu m, hist `it`, the depth scratch, the Gram
 * matrix. The _MAX form: max_iterations <= 200. */
#define SUBSFM_PROJ_VISIBLE_WORKSPACE_MAX_ITER(m, n, it) (SUBSFM_WS_I((size_t)(m) + 1) + 3 * SUBSFM_WS_I(SUBSFM_WS_MN(m, n)) + SUBSFM_WS_I((size_t)(n) + 1) + SUBSFM_WS_D(2 * SUBSFM_WS_MN(m, n)) + 3 * SUBSFM_WS_D(3 * SUBSFM_WS_MN(m, n)) + 2 * SUBSFM_WS_D(SUBSFM_WS_MN(m, n)) + 2 * SUBSFM_WS_D(4 * (size_t)(n)) + 2 * SUBSFM_WS_D(12 * (size_t)(m)) + SUBSFM_WS_D(m) + SUBSFM_WS_D(it) + SUBSFM_WS_PROJ_DEPTH(n) + SUBSFM_WS_PROJ_GRAM(n, 3 * (size_t)(m)))
#define SUBSFM_PROJ_VISIBLE_WORKSPACE_MAX(m, n) SUBSFM_PROJ_VISIBLE_WORKSPACE_MAX_ITER(m, n, 200)

/* refinement: the observation lists (tracks.c, sf_lm_obs_layout) of np points
 * and nobs observations: np + 1 size_t, nobs ints */
#define SUBSFM_WS_REFINE_OBS(np, nobs) (SUBSFM_WS_Z((size_t)(np) + 1) + SUBSFM_WS_I(nobs))
/* the Levenberg-Marquardt engine (lm.c, sf_lm_layout) for nf cameras of nnz
 * slots, np points, nobs observations, nc camera unknowns, a state of
 * `state` doubles: two states, r and r_new 2 nobs, weight nobs, Jc 2 nobs
 * nnz, Jp and G 6 nobs, V and L 9 np, gp Dp h dp 3 np, four nf nnz, the
 * block triangle nf (nf + 1) nnz^2 / 2, Ub nf nnz^2, the panel 48 nc
 * (3 x SF_LM_PANEL_POINTS 16), S nc^2, five nc, free_cam nf ints */
#define SUBSFM_WS_REFINE_LM(nf, np, nobs, nc, nnz, state) (2 * SUBSFM_WS_D(state) + 2 * SUBSFM_WS_D(2 * (size_t)(nobs)) + SUBSFM_WS_D(nobs) + SUBSFM_WS_D(2 * (size_t)(nobs) * (size_t)(nnz)) + 2 * SUBSFM_WS_D(6 * (size_t)(nobs)) + 2 * SUBSFM_WS_D(9 * (size_t)(np)) + 4 * SUBSFM_WS_D(3 * (size_t)(np)) + 4 * SUBSFM_WS_D((size_t)(nf) * (size_t)(nnz)) + SUBSFM_WS_D((size_t)(nf) * ((size_t)(nf) + 1) * (size_t)(nnz) * (size_t)(nnz) / 2) + SUBSFM_WS_D((size_t)(nf) * (size_t)(nnz) * (size_t)(nnz)) + SUBSFM_WS_D(48 * (size_t)(nc)) + SUBSFM_WS_D((size_t)(nc) * (size_t)(nc)) + 5 * SUBSFM_WS_D(nc) + SUBSFM_WS_I(nf))
/* the calibrated problem (calibrated.c, calibrated_layout) with nnz slots
 * and nc camera unknowns: cam_index nf nnz ints, order np ints, the 3 x 3
 * eigensolver's 102 + 12, RQ and RQE 9 nf, the dense observation lists, the
 * engine with a state of 14 nf + 3 np + 9 */
#define SUBSFM_WS_REFINE_CALIBRATED(nf, np, nnz, nc) (SUBSFM_WS_I((size_t)(nf) * (size_t)(nnz)) + SUBSFM_WS_I(np) + SUBSFM_WS_D(114) + 2 * SUBSFM_WS_D(9 * (size_t)(nf)) + SUBSFM_WS_REFINE_OBS(np, SUBSFM_WS_MN(nf, np)) + SUBSFM_WS_REFINE_LM(nf, np, SUBSFM_WS_MN(nf, np), nc, nnz, 14 * (size_t)(nf) + 3 * (size_t)(np) + 9))

/* subsfm_refine_solve() and subsfm_refine_solve_visible(), planar (8 slots,
 * 5 nf - 4 unknowns) or not (6 slots, 6 nf - 7 unknowns), any mask. */
#define SUBSFM_REFINE_WORKSPACE_MAX(nf, np) SUBSFM_WS_MAX(SUBSFM_WS_REFINE_CALIBRATED(nf, np, 6, 6 * (size_t)(nf) - 7), SUBSFM_WS_REFINE_CALIBRATED(nf, np, 8, 5 * (size_t)(nf) - 4))
/* subsfm_refine_projective_solve(), and subsfm_refine_projective_solve_visible()
 * with any mask (projective.c, sf_proj_layout): cam_index 12 m, order n, expP
 * m, expX n ints, BP 132 m, BX 12 n, the gauge's 12 x 5, Q 144, tau 5, the
 * gauge QR's 4544 (dormqr: 12 x 32 + 4160), the dense observation lists, the
 * engine with 12 slots, 11 m - 15 unknowns and a state of 12 m + 4 n. */
#define SUBSFM_REFINE_PROJECTIVE_WORKSPACE_MAX(m, n) (SUBSFM_WS_I(12 * (size_t)(m)) + 2 * SUBSFM_WS_I(n) + SUBSFM_WS_I(m) + SUBSFM_WS_D(132 * (size_t)(m)) + SUBSFM_WS_D(12 * (size_t)(n)) + SUBSFM_WS_D(60) + SUBSFM_WS_D(144) + SUBSFM_WS_D(5) + SUBSFM_WS_D(4544) + SUBSFM_WS_REFINE_OBS(n, SUBSFM_WS_MN(m, n)) + SUBSFM_WS_REFINE_LM(m, n, SUBSFM_WS_MN(m, n), 11 * (size_t)(m) - 15, 12, 12 * (size_t)(m) + 4 * (size_t)(n)))

/* ==== end workspace bounds ================================================= */

#ifdef __cplusplus
}
#endif

#endif /* SUBSFM_H */
