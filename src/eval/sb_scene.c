/*
 * sb_scene.c - the synthetic scenes of paper 000, section 4.1, Table 1 and
 * Fig. 2: points uniform in a truncated pyramid, translations in a 1-, 2- or
 * 3-dimensional subspace with tau = T_max / Z_min drawn from a range, random
 * rotations, images from equation (1), Gaussian pixel noise.
 *
 * The generator owns no memory, so a scene is drawn twice from the same
 * random state: a dry run that only checks that every point is in front of
 * every camera, then, if it is, the same draws again written to the outputs.
 * Outputs are thus only written for a scene that is returned. Within one run
 * the points and the frames are replayed from saved generator states instead
 * of being stored.
 */
#include "eval/eval.h"
#include <math.h>

/* A point counts as in front of camera i when its depth there is more than
 * this fraction of its depth in frame 0 (lambda of equation (1)). */
#define SB_MIN_RELATIVE_DEPTH 1e-3
/* Scenes drawn before giving up with SUBSFM_ERR_DEGENERATE. */
#define SB_MAX_ATTEMPTS 100
/* Largest noise std in normalised units (noise_px / f): far from overflow. */
#define SB_MAX_NOISE 1e100
/* The noise has its own stream (seeded from seed ^ this), so that the same
 * seed gives the same geometry with and without noise. */
#define SB_NOISE_STREAM 0x6e6f6973652d7362ull
/* struct_size of the first published layout of subsfm_sb_scene_options. */
#define SB_OPTIONS_FIRST_SIZE sizeof(subsfm_sb_scene_options)

void subsfm_sb_scene_options_init(subsfm_sb_scene_options *opts)
{
    if (!opts) return;
    opts->struct_size = sizeof *opts;
    opts->np = 20;
    opts->nf = 8;
    opts->motion = SUBSFM_MOTION_GENERAL;
    opts->fov_deg = 90.0;
    opts->depth_min = 100.0;
    opts->depth_max = 400.0;
    opts->tau_min = 0.1;
    opts->tau_max = 0.2;
    opts->max_rotation_deg = 10.0;
    opts->image_size_px = 500.0;
    opts->noise_px = 0.0;
    opts->seed = 0;
}

/* f = (image_size / 2) / tan(fov / 2) in pixels. */
static double focal_length(const subsfm_sb_scene_options *o)
{
    return 0.5 * o->image_size_px / tan(0.5 * SF_RAD_PER_DEG * o->fov_deg);
}

static subsfm_status check_options(const subsfm_sb_scene_options *o)
{
    int overflow = 0;
    double v[9];
    if (o->np < 1 || o->nf < 2) return SUBSFM_ERR_BAD_SIZE;
    sf_size_mul3((size_t)o->nf, (size_t)o->np, 2 * sizeof(double), &overflow);
    if (overflow) return SUBSFM_ERR_SIZE_OVERFLOW;
    v[0] = o->fov_deg; v[1] = o->depth_min; v[2] = o->depth_max; v[3] = o->tau_min;
    v[4] = o->tau_max; v[5] = o->max_rotation_deg; v[6] = o->image_size_px;
    v[7] = o->noise_px; v[8] = 0.0;
    if (!sf_all_finite(v, 9)) return SUBSFM_ERR_BAD_OPTION;
    if (o->motion != SUBSFM_MOTION_GENERAL && o->motion != SUBSFM_MOTION_PLANAR &&
        o->motion != SUBSFM_MOTION_LINEAR)
        return SUBSFM_ERR_BAD_OPTION;
    if (!(o->fov_deg > 0.0 && o->fov_deg < 180.0)) return SUBSFM_ERR_BAD_OPTION;
    if (!(o->depth_min > 0.0 && o->depth_min <= o->depth_max)) return SUBSFM_ERR_BAD_OPTION;
    /* tau < 1 keeps every point in front of the plane z = 0 of every camera
     * centre, since |T^i| <= tau Z_min < Z_p. */
    if (!(o->tau_min >= 0.0 && o->tau_min <= o->tau_max && o->tau_max < 1.0))
        return SUBSFM_ERR_BAD_OPTION;
    if (!(o->max_rotation_deg >= 0.0 && o->max_rotation_deg <= 90.0)) return SUBSFM_ERR_BAD_OPTION;
    if (!(o->image_size_px > 0.0) || !(o->noise_px >= 0.0)) return SUBSFM_ERR_BAD_OPTION;
    /* the noise in normalised units must stay far from overflow (the
     * coordinates are bounded by tan(fov / 2) / SB_MIN_RELATIVE_DEPTH) */
    if (o->noise_px > 0.0 && !(o->noise_px / focal_length(o) <= SB_MAX_NOISE)) return SUBSFM_ERR_BAD_OPTION;
    return SUBSFM_OK;
}

/* One point: depth Z uniform in [depth_min, depth_max] and normalised
 * coordinates x_p = (x, y, 1) with x, y uniform in [-tan(fov/2), tan(fov/2)],
 * that is X_p = Z x_p uniform across the pyramid's cross-section at Z. */
static void draw_point(double xp[3], double *Z, sf_rng *g, const subsfm_sb_scene_options *o)
{
    double h = tan(0.5 * SF_RAD_PER_DEG * o->fov_deg);
    *Z = sf_rng_uniform_in(g, o->depth_min, o->depth_max);
    xp[0] = sf_rng_uniform_in(g, -h, h);
    xp[1] = sf_rng_uniform_in(g, -h, h);
    xp[2] = 1.0;
}

/* A unit vector perpendicular to the unit vector n: n x e_k for the axis e_k
 * least aligned with n, normalised. */
static void perpendicular(double e[3], const double n[3])
{
    double axis[3] = { 0.0, 0.0, 0.0 }, len;
    int k = 0;
    if (fabs(n[1]) < fabs(n[k])) k = 1;
    if (fabs(n[2]) < fabs(n[k])) k = 2;
    axis[k] = 1.0;
    sf_cross3(e, n, axis);
    len = sf_norm3(e);
    e[0] /= len; e[1] /= len; e[2] /= len;
}

/* An orthonormal basis B[dim][3] of the subspace the translations live in and
 * the normal reported with it: general, the whole space (normal 0); planar,
 * the plane perpendicular to a uniformly random unit normal; linear, a
 * uniformly random direction (normal: a unit vector perpendicular to it).
 * Returns dim. */
static int translation_subspace(double B[9], double normal[3], sf_rng *g, int motion)
{
    double u[3];
    int k;
    if (motion == SUBSFM_MOTION_GENERAL) {
        sf_mat3_identity(B);
        normal[0] = normal[1] = normal[2] = 0.0;
        return 3;
    }
    sf_rng_unit_vector3(g, u);
    if (motion == SUBSFM_MOTION_PLANAR) {
        perpendicular(B, u);
        sf_cross3(B + 3, u, B);
        for (k = 0; k < 3; ++k) normal[k] = u[k];
        return 2;
    }
    for (k = 0; k < 3; ++k) B[k] = u[k];
    perpendicular(normal, B);
    return 1;
}

/* The motion of one frame i >= 1: R^i about a uniform axis by an angle uniform
 * in [0, max_rotation], and the unscaled translation t = sum_k c_k B_k with
 * c_k i.i.d. N(0, 1) (isotropic within the subspace). */
static void draw_motion(double R[9], double t[3], sf_rng *g, const subsfm_sb_scene_options *o,
                        const double B[9], int dim)
{
    double axis[3], angle;
    int j, k;
    sf_rng_unit_vector3(g, axis);
    angle = SF_RAD_PER_DEG * sf_rng_uniform_in(g, 0.0, o->max_rotation_deg);
    for (k = 0; k < 3; ++k) axis[k] *= angle;
    sf_rotation_exp(R, axis);
    t[0] = t[1] = t[2] = 0.0;
    for (j = 0; j < dim; ++j) {
        double c = sf_rng_normal(g);
        for (k = 0; k < 3; ++k) t[k] += c * B[3 * j + k];
    }
}

/* Equation (1): lambda x^i = R^i (x_p - T^i / Z_p). Writes (x, y) of x^i to
 * out (unless NULL) and returns 1 when the point is in front of the camera. */
static int project(double *out, const double R[9], const double T[3], const double xp[3],
                   double Z)
{
    double d[3], q[3];
    int k;
    for (k = 0; k < 3; ++k) d[k] = xp[k] - T[k] / Z;
    sf_mat3_apply(q, R, d);
    if (!(q[2] > SB_MIN_RELATIVE_DEPTH)) return 0;
    if (out) {
        out[0] = q[0] / q[2];
        out[1] = q[1] / q[2];
    }
    return 1;
}

/* Draws one scene from *g (which ends past its draws) and returns 1 when every
 * point is in front of every camera. Outputs that are NULL are not written;
 * with all NULL this is the dry run. x, R, T and Z may be written before a 0
 * is returned: only the dry run may fail. */
static int draw_scene(double *x, double *R, double *T, double *Z, double *normal,
                      double *tau_out, sf_rng *g, const subsfm_sb_scene_options *o)
{
    const size_t np = (size_t)o->np, nf = (size_t)o->nf;
    sf_rng points = *g, frames, pts;
    double B[9], n[3], xp[3], z, Ri[9], Ti[3];
    double zmin = HUGE_VAL, tmax = 0.0, tau, scale;
    size_t i, p;
    int dim, k;

    for (p = 0; p < np; ++p) {
        draw_point(xp, &z, g, o);
        zmin = fmin(zmin, z);
    }
    dim = translation_subspace(B, n, g, o->motion);
    tau = sf_rng_uniform_in(g, o->tau_min, o->tau_max);
    frames = *g;
    for (i = 1; i < nf; ++i) {
        draw_motion(Ri, Ti, g, o, B, dim);
        tmax = fmax(tmax, sf_norm3(Ti));
    }
    if (!(tmax > 0.0)) return 0; /* all coefficients zero: probability 0 */
    scale = tau * zmin / tmax;   /* then max_i |T^i| / min_p Z_p = tau */

    for (i = 0; i < nf; ++i) {
        if (i == 0) {
            sf_mat3_identity(Ri);
            Ti[0] = Ti[1] = Ti[2] = 0.0;
        } else {
            draw_motion(Ri, Ti, &frames, o, B, dim);
            for (k = 0; k < 3; ++k) Ti[k] *= scale;
        }
        if (R) for (k = 0; k < 9; ++k) R[9 * i + k] = Ri[k];
        if (T) for (k = 0; k < 3; ++k) T[3 * i + k] = Ti[k];
        pts = points;
        for (p = 0; p < np; ++p) {
            draw_point(xp, &z, &pts, o);
            if (!project(x ? x + 2 * (i * np + p) : NULL, Ri, Ti, xp, z)) return 0;
            if (i == 0 && Z) Z[p] = z;
        }
    }
    if (normal) for (k = 0; k < 3; ++k) normal[k] = n[k];
    if (tau_out) *tau_out = tau;
    return 1;
}

/* Gaussian noise of noise_px pixels on every coordinate, frame 0 included:
 * noise_px / f in normalised coordinates, f = (image_size / 2) / tan(fov / 2). */
static void add_noise(double *x, const subsfm_sb_scene_options *o)
{
    const size_t n = 2 * (size_t)o->nf * (size_t)o->np;
    double sigma = o->noise_px / focal_length(o);
    sf_rng r;
    size_t k;
    if (o->noise_px == 0.0) return;
    sf_rng_seed(&r, o->seed ^ SB_NOISE_STREAM);
    for (k = 0; k < n; ++k) x[k] += sigma * sf_rng_normal(&r);
}

subsfm_status subsfm_sb_scene_generate(double *x, double *R, double *T, double *Z,
                                       double *normal, double *tau_out,
                                       const subsfm_sb_scene_options *opts)
{
    subsfm_sb_scene_options o, defaults;
    sf_rng g, start;
    subsfm_status st;
    int attempt;
    if (!x || !R || !T || !Z || !opts) return SUBSFM_ERR_NULL_POINTER;
    /* Only one layout exists so far: a later, longer one will still accept
     * this size and give the fields it adds their defaults. */
    subsfm_sb_scene_options_init(&defaults);
    st = sf_options_adopt(&o, &defaults, sizeof o, opts, SB_OPTIONS_FIRST_SIZE);
    if (st != SUBSFM_OK) return st;
    st = check_options(&o);
    if (st != SUBSFM_OK) return st;

    sf_rng_seed(&g, o.seed);
    for (attempt = 0; attempt < SB_MAX_ATTEMPTS; ++attempt) {
        start = g;
        if (draw_scene(NULL, NULL, NULL, NULL, NULL, NULL, &g, &o)) {
            draw_scene(x, R, T, Z, normal, tau_out, &start, &o);
            add_noise(x, &o);
            return SUBSFM_OK;
        }
    }
    return SUBSFM_ERR_DEGENERATE;
}
