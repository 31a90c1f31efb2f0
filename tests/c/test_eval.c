/* test_eval.c - Check suite for src/eval: the error measures of paper 000,
 * section 4, on known angles and at the limits of their accuracy, the
 * outlier rule, and the small-baseline scene generator (Table 1). */
#include "testutil.h"
#include <float.h>
#include "core/core.h"
#include "core/linalg.h"
#ifndef SUBSFM_ASAN
#include "alloc_count.h"
#endif
#include <limits.h>

#define DEG (3.14159265358979323846 / 180.0)
#define SENTINEL (-12345.0)

/* ---- error measures ------------------------------------------------------- */

/* The rotation by `deg` degrees about the unit axis u. */
static void rotation_deg(double R[9], const double u[3], double deg)
{
    double w[3] = { u[0] * deg * DEG, u[1] * deg * DEG, u[2] * deg * DEG };
    sf_rotation_exp(R, w);
}

START_TEST(rotation_error_known_angles)
{
    static const double angles[] = { 1e-9, 1e-6, 1e-3, 1.0, 45.0, 90.0, 179.0 };
    const double axis[3] = { 0.48, 0.6, 0.64 }; /* unit */
    const double other[3] = { 0.0, 0.6, -0.8 };
    double I[9], Rt[9], D[9], Re[9], e;
    size_t k;
    sf_mat3_identity(I);
    rotation_deg(Rt, other, 33.0);
    for (k = 0; k < sizeof angles / sizeof angles[0]; ++k) {
        /* Against the identity the angle is resolved to relative precision,
         * 1e-9 degree included (acos would give 0 there). */
        rotation_deg(D, axis, angles[k]);
        ck_assert_int_eq(subsfm_rotation_error(&e, I, D), SUBSFM_OK);
        ck_assert_double_eq_tol(e, angles[k], 1e-12 * angles[k]);
        /* R_true = Rt, R_est = D^T Rt: R_true R_est^T = Rt Rt^T D = D up to rounding */
        sf_mat3_mul_at_b(Re, D, Rt);
        ck_assert_int_eq(subsfm_rotation_error(&e, Rt, Re), SUBSFM_OK);
        ck_assert_double_eq_tol(e, angles[k], 1e-12);
    }
    ck_assert_int_eq(subsfm_rotation_error(&e, Rt, Rt), SUBSFM_OK);
    ck_assert_double_lt(e, 1e-13);
}
END_TEST

START_TEST(rotation_error_mean_skips_frame_0)
{
    const double axis[3] = { 0.0, 0.0, 1.0 };
    double Rt[4 * 9], Re[4 * 9], m = SENTINEL;
    int i, k;
    for (i = 0; i < 4; ++i) {
        sf_mat3_identity(Rt + 9 * i);
        rotation_deg(Re + 9 * i, axis, (double)i); /* 0, 1, 2, 3 degrees */
    }
    for (k = 0; k < 9; ++k) Rt[k] = Re[k] = NAN; /* frame 0 is not read */
    ck_assert_int_eq(subsfm_rotation_error_mean(&m, Rt, Re, 4), SUBSFM_OK);
    ck_assert_double_eq_tol(m, 2.0, 1e-12);
    ck_assert_int_eq(subsfm_rotation_error_mean(&m, Rt, Re, 2), SUBSFM_OK);
    ck_assert_double_eq_tol(m, 1.0, 1e-12);
}
END_TEST

START_TEST(rotation_error_statuses)
{
    double I[9], bad[9], e = SENTINEL;
    sf_mat3_identity(I);
    sf_mat3_identity(bad);
    bad[4] = INFINITY;
    ck_assert_int_eq(subsfm_rotation_error(NULL, I, I), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_rotation_error(&e, NULL, I), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_rotation_error(&e, I, NULL), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_rotation_error(&e, I, bad), SUBSFM_ERR_NONFINITE);
    bad[4] = NAN;
    ck_assert_int_eq(subsfm_rotation_error(&e, bad, I), SUBSFM_ERR_NONFINITE);
    ck_assert_int_eq(subsfm_rotation_error_mean(NULL, I, I, 2), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_rotation_error_mean(&e, NULL, I, 2), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_rotation_error_mean(&e, I, NULL, 2), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_rotation_error_mean(&e, I, I, 1), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_rotation_error_mean(&e, I, I, -3), SUBSFM_ERR_BAD_SIZE);
    {
        double two[18];
        int k;
        for (k = 0; k < 18; ++k) two[k] = (k % 4 == 0) ? 1.0 : 0.0;
        two[9 + 4] = NAN;
        ck_assert_int_eq(subsfm_rotation_error_mean(&e, two, two, 2), SUBSFM_ERR_NONFINITE);
    }
    ck_assert_double_eq(e, SENTINEL);
}
END_TEST

START_TEST(vector_angle_known_angles)
{
    static const double angles[] = { 1e-9, 1e-6, 1.0, 30.0, 90.0, 150.0, 180.0 - 1e-6 };
    static const double scales[] = { 1.0, 1e300, 1e-300, 4.9e-324 * 1e10 };
    size_t k, s;
    double e;
    for (k = 0; k < sizeof angles / sizeof angles[0]; ++k) {
        for (s = 0; s < sizeof scales / sizeof scales[0]; ++s) {
            double a[3] = { scales[s], 0.0, 0.0 };
            double b[3] = { 3.0 * cos(angles[k] * DEG), 3.0 * sin(angles[k] * DEG), 0.0 };
            ck_assert_int_eq(subsfm_vector_angle_error(&e, a, b, 3), SUBSFM_OK);
            ck_assert_double_eq_tol(e, angles[k], 1e-12 * angles[k]);
        }
    }
    {
        /* a sign flip is a real error of 180 degrees, for translations and depths */
        double Z[5] = { 100, 200, 150, 390, 120 }, mZ[5], T[3 * 3] = { 0, 0, 0, 1, 2, 3, -2, 0.5, 1 };
        double T2[9];
        int i;
        for (i = 0; i < 5; ++i) mZ[i] = -Z[i];
        ck_assert_int_eq(subsfm_depth_error(&e, Z, mZ, 5), SUBSFM_OK);
        ck_assert_double_eq(e, 180.0);
        ck_assert_int_eq(subsfm_depth_error(&e, Z, Z, 5), SUBSFM_OK);
        ck_assert_double_eq(e, 0.0);
        for (i = 0; i < 9; ++i) T2[i] = -7.0 * T[i];
        T2[0] = 99.0; /* row 0 is not read */
        ck_assert_int_eq(subsfm_translation_error(&e, T, T2, 3), SUBSFM_OK);
        ck_assert_double_eq(e, 180.0);
        for (i = 0; i < 9; ++i) T2[i] = 1e-3 * T[i]; /* the global scale does not matter */
        ck_assert_int_eq(subsfm_translation_error(&e, T, T2, 3), SUBSFM_OK);
        ck_assert_double_lt(e, 1e-12);
        /* a single-entry vector: 0 or 180 */
        ck_assert_int_eq(subsfm_depth_error(&e, Z, mZ + 1, 1), SUBSFM_OK);
        ck_assert_double_eq(e, 180.0);
        /* translation error of a known angle: every T^i in the xy plane,
         * rotated by 20 degrees about z */
        {
            const double z[3] = { 0, 0, 1 };
            double Rz[9];
            rotation_deg(Rz, z, 20.0);
            T[5] = T[8] = 0.0;
            sf_mat3_apply(T2 + 3, Rz, T + 3);
            sf_mat3_apply(T2 + 6, Rz, T + 6);
            ck_assert_int_eq(subsfm_translation_error(&e, T, T2, 3), SUBSFM_OK);
            ck_assert_double_eq_tol(e, 20.0, 1e-11);
        }
    }
}
END_TEST

START_TEST(normal_error_is_sign_invariant)
{
    static const double angles[] = { 1e-9, 1e-3, 30.0, 89.0, 90.0 };
    size_t k;
    double e;
    for (k = 0; k < sizeof angles / sizeof angles[0]; ++k) {
        double a[3] = { 0.0, 0.0, 2.0 };
        double b[3] = { sin(angles[k] * DEG), 0.0, cos(angles[k] * DEG) };
        double mb[3] = { -b[0], -b[1], -b[2] };
        ck_assert_int_eq(subsfm_normal_error(&e, a, b), SUBSFM_OK);
        ck_assert_double_eq_tol(e, angles[k], 1e-12 * angles[k]);
        ck_assert_int_eq(subsfm_normal_error(&e, a, mb), SUBSFM_OK);
        ck_assert_double_eq_tol(e, angles[k], 1e-12 * angles[k]);
        /* the plain angle of the flipped normal is 180 - angle */
        ck_assert_int_eq(subsfm_vector_angle_error(&e, a, mb, 3), SUBSFM_OK);
        ck_assert_double_eq_tol(e, 180.0 - angles[k], 1e-12);
    }
}
END_TEST

START_TEST(vector_measure_statuses)
{
    double a[3] = { 1, 2, 3 }, z[3] = { 0, 0, 0 }, nan3[3] = { 1, NAN, 0 }, e = SENTINEL;
    double T[6] = { 0, 0, 0, 1, 2, 3 };
    ck_assert_int_eq(subsfm_vector_angle_error(NULL, a, a, 3), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_vector_angle_error(&e, NULL, a, 3), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_vector_angle_error(&e, a, NULL, 3), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_vector_angle_error(&e, a, a, 0), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_vector_angle_error(&e, a, nan3, 3), SUBSFM_ERR_NONFINITE);
    ck_assert_int_eq(subsfm_vector_angle_error(&e, z, a, 3), SUBSFM_ERR_DEGENERATE);
    ck_assert_int_eq(subsfm_vector_angle_error(&e, a, z, 3), SUBSFM_ERR_DEGENERATE);

    ck_assert_int_eq(subsfm_translation_error(NULL, T, T, 2), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_translation_error(&e, NULL, T, 2), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_translation_error(&e, T, NULL, 2), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_translation_error(&e, T, T, 1), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_translation_error(&e, T, T, 0), SUBSFM_ERR_BAD_SIZE);
    T[4] = INFINITY;
    ck_assert_int_eq(subsfm_translation_error(&e, T, T, 2), SUBSFM_ERR_NONFINITE);
    {
        double T0[6] = { 5, 5, 5, 0, 0, 0 }; /* only frame 0 is nonzero: no motion */
        double T1[6] = { 0, 0, 0, 1, 0, 0 };
        ck_assert_int_eq(subsfm_translation_error(&e, T0, T1, 2), SUBSFM_ERR_DEGENERATE);
    }

    ck_assert_int_eq(subsfm_depth_error(NULL, a, a, 3), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_depth_error(&e, NULL, a, 3), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_depth_error(&e, a, NULL, 3), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_depth_error(&e, a, a, 0), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_depth_error(&e, a, a, -1), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_depth_error(&e, nan3, a, 3), SUBSFM_ERR_NONFINITE);
    ck_assert_int_eq(subsfm_depth_error(&e, a, z, 3), SUBSFM_ERR_DEGENERATE);

    ck_assert_int_eq(subsfm_normal_error(NULL, a, a), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_normal_error(&e, NULL, a), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_normal_error(&e, a, NULL), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_normal_error(&e, a, nan3), SUBSFM_ERR_NONFINITE);
    ck_assert_int_eq(subsfm_normal_error(&e, z, a), SUBSFM_ERR_DEGENERATE);
    ck_assert_double_eq(e, SENTINEL);
}
END_TEST

/* ---- outlier rule ----------------------------------------------------------- */

START_TEST(outliers_on_a_constructed_table)
{
    enum { NT = 200, NPAR = 3 };
    static double err[NT][NPAR], copy[NT][NPAR];
    int flags[NT], n = -1, t, k;
    for (t = 0; t < NT; ++t)
        for (k = 0; k < NPAR; ++k) err[t][k] = 1.0 + 0.5 * sin(1.0 + 7.0 * t + 3.0 * k);
    err[17][2] = 1000.0; /* far above mean + 8 std in parameter 2 */
    err[50][0] = NAN;    /* non-finite: an outlier, left out of the statistics */
    err[90][1] = INFINITY;
    memcpy(copy, err, sizeof err);
    ck_assert_int_eq(subsfm_outliers(flags, &n, &err[0][0], NT, NPAR, 8.0), SUBSFM_OK);
    ck_assert_int_eq(memcmp(copy, err, sizeof err), 0); /* the caller's table is not modified */
    ck_assert_int_eq(n, 3);
    for (t = 0; t < NT; ++t) ck_assert_int_eq(flags[t], t == 17 || t == 50 || t == 90);
    /* without the flags array: the same count */
    n = -1;
    ck_assert_int_eq(subsfm_outliers(NULL, &n, &err[0][0], NT, NPAR, 8.0), SUBSFM_OK);
    ck_assert_int_eq(n, 3);
    /* 1000 is about 14 deviations above the mean of column 2 (std about
     * 1000/sqrt(200)): k_sigma = 20 keeps it, the non-finite ones stay out */
    ck_assert_int_eq(subsfm_outliers(flags, &n, &err[0][0], NT, NPAR, 20.0), SUBSFM_OK);
    ck_assert_int_eq(n, 2);
    ck_assert_int_eq(flags[17], 0);
    /* k_sigma = 0: every error above its column mean is an outlier */
    for (t = 0; t < NT; ++t) err[t][0] = err[t][1] = err[t][2] = (t < 50) ? 1.0 : 0.0;
    ck_assert_int_eq(subsfm_outliers(flags, &n, &err[0][0], NT, NPAR, 0.0), SUBSFM_OK);
    ck_assert_int_eq(n, 50);
    /* identical errors: no outlier whatever k_sigma */
    for (t = 0; t < NT; ++t) err[t][0] = err[t][1] = err[t][2] = 0.1;
    ck_assert_int_eq(subsfm_outliers(flags, &n, &err[0][0], NT, NPAR, 0.0), SUBSFM_OK);
    ck_assert_int_eq(n, 0);
    /* errors near DBL_MAX: the column sums must not overflow into a NaN limit
     * (which would flag nothing); k_sigma = 0 flags the trials above the mean */
    for (t = 0; t < NT; ++t) err[t][0] = err[t][1] = err[t][2] = (t < 50) ? DBL_MAX : DBL_MAX / 4;
    ck_assert_int_eq(subsfm_outliers(flags, &n, &err[0][0], NT, NPAR, 0.0), SUBSFM_OK);
    ck_assert_int_eq(n, 50);
    for (t = 0; t < NT; ++t) ck_assert_int_eq(flags[t], t < 50);
}
END_TEST

START_TEST(outliers_statuses)
{
    double err[4] = { 1, 2, 3, 4 };
    int flags[4] = { 7, 7, 7, 7 }, n = 7;
    ck_assert_int_eq(subsfm_outliers(flags, NULL, err, 4, 1, 8.0), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_outliers(flags, &n, NULL, 4, 1, 8.0), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_outliers(flags, &n, err, 0, 1, 8.0), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_outliers(flags, &n, err, 4, 0, 8.0), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_outliers(flags, &n, err, 1, SUBSFM_OUTLIERS_MAX_PARAMS + 1, 8.0),
                     SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_outliers(flags, &n, err, 4, 1, -1.0), SUBSFM_ERR_BAD_OPTION);
    ck_assert_int_eq(subsfm_outliers(flags, &n, err, 4, 1, NAN), SUBSFM_ERR_BAD_OPTION);
    ck_assert_int_eq(subsfm_outliers(flags, &n, err, 4, 1, INFINITY), SUBSFM_ERR_BAD_OPTION);
    ck_assert_int_eq(n, 7);
    ck_assert_int_eq(flags[0] + flags[3], 14);
    /* SUBSFM_ERR_SIZE_OVERFLOW needs ntrials * nparams * 8 > SIZE_MAX: only
     * reachable where size_t is 32 bits. */
    if (sizeof(size_t) == 4) {
        ck_assert_int_eq(subsfm_outliers(NULL, &n, err, INT_MAX, 64, 8.0), SUBSFM_ERR_SIZE_OVERFLOW);
    }
    ck_assert_int_eq(subsfm_outliers(flags, &n, err, 4, 1, 8.0), SUBSFM_OK);
    ck_assert_int_eq(n, 0);
}
END_TEST

/* ---- scene generator ---------------------------------------------------------- */

/* A scene's outputs, in one test buffer. */
typedef struct scene {
    int np, nf;
    tu_buffer buf;
    double *x, *R, *T, *Z, normal[3], tau;
} scene;

static scene scene_alloc(int np, int nf)
{
    scene s;
    size_t nx = 2 * (size_t)np * (size_t)nf;
    s.np = np;
    s.nf = nf;
    s.buf = tu_alloc(sizeof(double) * (nx + 12 * (size_t)nf + (size_t)np), 0);
    s.x = (double *)s.buf.ptr;
    s.R = s.x + nx;
    s.T = s.R + 9 * (size_t)nf;
    s.Z = s.T + 3 * (size_t)nf;
    s.tau = SENTINEL;
    return s;
}

static void scene_free(scene *s) { tu_free(&s->buf); }

static subsfm_status scene_draw(scene *s, const subsfm_sb_scene_options *o)
{
    return subsfm_sb_scene_generate(s->x, s->R, s->T, s->Z, s->normal, &s->tau, o);
}

static subsfm_sb_scene_options options(int motion, uint64_t seed)
{
    subsfm_sb_scene_options o;
    subsfm_sb_scene_options_init(&o);
    o.motion = motion;
    o.seed = seed;
    return o;
}

static const int motions[3] = { SUBSFM_MOTION_GENERAL, SUBSFM_MOTION_PLANAR, SUBSFM_MOTION_LINEAR };

START_TEST(scene_defaults_are_table_1)
{
    subsfm_sb_scene_options o;
    memset(&o, 0xff, sizeof o);
    subsfm_sb_scene_options_init(&o);
    ck_assert_uint_eq(o.struct_size, sizeof o);
    ck_assert_int_eq(o.np, 20);
    ck_assert_int_eq(o.nf, 8);
    ck_assert_int_eq(o.motion, SUBSFM_MOTION_GENERAL);
    ck_assert_double_eq(o.fov_deg, 90.0);
    ck_assert_double_eq(o.depth_min, 100.0);
    ck_assert_double_eq(o.depth_max, 400.0);
    ck_assert_double_eq(o.tau_min, 0.1);
    ck_assert_double_eq(o.tau_max, 0.2);
    ck_assert_double_eq(o.max_rotation_deg, 10.0);
    ck_assert_double_eq(o.image_size_px, 500.0);
    ck_assert_double_eq(o.noise_px, 0.0);
    ck_assert_uint_eq(o.seed, 0);
    subsfm_sb_scene_options_init(NULL); /* no crash */
}
END_TEST

START_TEST(scene_is_deterministic)
{
    int m;
    for (m = 0; m < 3; ++m) {
        subsfm_sb_scene_options o = options(motions[m], 42);
        scene a = scene_alloc(o.np, o.nf), b = scene_alloc(o.np, o.nf);
        o.noise_px = 1.0;
        ck_assert_int_eq(scene_draw(&a, &o), SUBSFM_OK);
        ck_assert_int_eq(scene_draw(&b, &o), SUBSFM_OK);
        ck_assert_int_eq(memcmp(a.x, b.x, sizeof(double) * 2 * 20 * 8), 0);
        ck_assert_int_eq(memcmp(a.R, b.R, sizeof(double) * 9 * 8), 0);
        ck_assert_int_eq(memcmp(a.T, b.T, sizeof(double) * 3 * 8), 0);
        ck_assert_int_eq(memcmp(a.Z, b.Z, sizeof(double) * 20), 0);
        ck_assert_int_eq(memcmp(a.normal, b.normal, sizeof a.normal), 0);
        ck_assert_int_eq(memcmp(&a.tau, &b.tau, sizeof a.tau), 0);
        o.seed = 43;
        ck_assert_int_eq(scene_draw(&b, &o), SUBSFM_OK);
        ck_assert_int_ne(memcmp(a.x, b.x, sizeof(double) * 2 * 20 * 8), 0);
        ck_assert_int_ne(memcmp(a.Z, b.Z, sizeof(double) * 20), 0);
        ck_assert_int_ne(memcmp(a.T + 3, b.T + 3, sizeof(double) * 3 * 7), 0);
        scene_free(&a);
        scene_free(&b);
    }
}
END_TEST

/* max_i |T^i| / min_p Z_p */
static double scene_tau(const scene *s)
{
    double tmax = 0.0, zmin = HUGE_VAL;
    int i, p;
    for (i = 0; i < s->nf; ++i) tmax = fmax(tmax, sf_norm3(s->T + 3 * i));
    for (p = 0; p < s->np; ++p) zmin = fmin(zmin, s->Z[p]);
    return tmax / zmin;
}

START_TEST(scene_geometry_is_as_promised)
{
    const double h = 1.0; /* tan(90 deg / 2) */
    int m, seed, i, p, k;
    for (m = 0; m < 3; ++m) {
        for (seed = 0; seed < 20; ++seed) {
            subsfm_sb_scene_options o = options(motions[m], (uint64_t)seed);
            scene s = scene_alloc(o.np, o.nf);
            double I[9];
            o.tau_min = 0.3;
            o.tau_max = 0.6;
            ck_assert_int_eq(scene_draw(&s, &o), SUBSFM_OK);
            /* tau in range and equal to T_max / Z_min */
            ck_assert(s.tau >= 0.3 && s.tau <= 0.6);
            ck_assert_double_eq_tol(scene_tau(&s), s.tau, 1e-15);
            /* frame 0: R = I, T = 0, points inside the field of view and depth range */
            sf_mat3_identity(I);
            ck_assert_int_eq(memcmp(s.R, I, sizeof I), 0);
            ck_assert(s.T[0] == 0.0 && s.T[1] == 0.0 && s.T[2] == 0.0);
            for (p = 0; p < o.np; ++p) {
                ck_assert(fabs(s.x[2 * p]) <= h && fabs(s.x[2 * p + 1]) <= h);
                ck_assert(s.Z[p] >= 100.0 && s.Z[p] <= 400.0);
            }
            for (i = 1; i < o.nf; ++i) {
                double RRt[9], e;
                const double *Ri = s.R + 9 * i;
                /* rotations: orthonormal, det 1, angle at most max_rotation */
                sf_mat3_mul_a_bt(RRt, Ri, Ri);
                ck_assert_double_lt(tu_max_abs_diff(RRt, I, 9), 1e-15);
                ck_assert_double_eq_tol(sf_mat3_det(Ri), 1.0, 1e-15);
                ck_assert_int_eq(subsfm_rotation_error(&e, I, Ri), SUBSFM_OK);
                ck_assert_double_le(e, 10.0 + 1e-12);
                /* equation (1) reproduces x; every point in front of camera i */
                for (p = 0; p < o.np; ++p) {
                    double d[3], q[3];
                    for (k = 0; k < 2; ++k) d[k] = s.x[2 * p + k] - s.T[3 * i + k] / s.Z[p];
                    d[2] = 1.0 - s.T[3 * i + 2] / s.Z[p];
                    sf_mat3_apply(q, Ri, d);
                    ck_assert_double_gt(q[2], 1e-3);
                    ck_assert_double_eq_tol(q[0] / q[2], s.x[2 * (i * o.np + p)], 1e-15);
                    ck_assert_double_eq_tol(q[1] / q[2], s.x[2 * (i * o.np + p) + 1], 1e-15);
                }
            }
            scene_free(&s);
        }
    }
}
END_TEST

/* Singular values of [T^1 .. T^{nf-1}] (3 x (nf-1), column-major = T rows). */
static void translation_singular_values(double sv[3], const scene *s)
{
    double A[3 * 64], work[1024];
    size_t lw;
    int n = s->nf - 1;
    ck_assert_int_le(n, 64);
    memcpy(A, s->T + 3, sizeof(double) * 3 * (size_t)n);
    ck_assert_int_eq(sf_svd_lwork('N', 'N', 3, n, &lw), SUBSFM_OK);
    ck_assert_uint_le(lw, 1024);
    sv[0] = sv[1] = sv[2] = 0.0;
    ck_assert_int_eq(sf_svd('N', 'N', 3, n, A, 3, sv, NULL, 1, NULL, 1, work, lw), SUBSFM_OK);
}

START_TEST(scene_translation_rank_and_normal)
{
    int m, seed, i;
    for (m = 0; m < 3; ++m) {
        for (seed = 0; seed < 20; ++seed) {
            subsfm_sb_scene_options o = options(motions[m], (uint64_t)seed);
            scene s = scene_alloc(o.np, o.nf);
            double sv[3];
            int rank = 3 - m; /* general 3, planar 2, linear 1 */
            ck_assert_int_eq(scene_draw(&s, &o), SUBSFM_OK);
            translation_singular_values(sv, &s);
            /* exactly rank 3/2/1: the others vanish to rounding, these do not */
            ck_assert_double_gt(sv[rank - 1], 1e-3 * sv[0]);
            if (rank < 3) ck_assert_double_lt(sv[rank], 1e-15 * sv[0]);
            if (m == 0) {
                ck_assert(s.normal[0] == 0.0 && s.normal[1] == 0.0 && s.normal[2] == 0.0);
            } else {
                /* planar: the normal of the plane of motion; linear: a unit
                 * vector perpendicular to the line. Both orthogonal to every T^i. */
                ck_assert_double_eq_tol(sf_norm3(s.normal), 1.0, 1e-15);
                for (i = 1; i < o.nf; ++i)
                    ck_assert_double_lt(fabs(sf_dot3(s.normal, s.T + 3 * i)),
                                        1e-15 * sf_norm3(s.T + 3 * i));
            }
            scene_free(&s);
        }
    }
}
END_TEST

START_TEST(scene_rank_with_few_frames)
{
    /* nf - 1 = 2 moving frames: general motion has rank 2 = min(3, nf - 1) */
    subsfm_sb_scene_options o = options(SUBSFM_MOTION_GENERAL, 5);
    scene s;
    double sv[3];
    o.nf = 3;
    s = scene_alloc(o.np, o.nf);
    ck_assert_int_eq(scene_draw(&s, &o), SUBSFM_OK);
    translation_singular_values(sv, &s);
    ck_assert_double_gt(sv[1], 1e-3 * sv[0]);
    scene_free(&s);
}
END_TEST

START_TEST(scene_noise_level_and_unchanged_geometry)
{
    subsfm_sb_scene_options o = options(SUBSFM_MOTION_PLANAR, 7);
    scene clean, noisy;
    const double f = 250.0; /* 500 px, 90 degrees */
    double ss = 0.0, sum = 0.0, mean, sd;
    size_t k, n;
    o.np = 1000;
    o.nf = 8;
    n = 2 * (size_t)o.np * (size_t)o.nf;
    clean = scene_alloc(o.np, o.nf);
    noisy = scene_alloc(o.np, o.nf);
    ck_assert_int_eq(scene_draw(&clean, &o), SUBSFM_OK);
    o.noise_px = 1.5;
    ck_assert_int_eq(scene_draw(&noisy, &o), SUBSFM_OK);
    /* the noise has its own stream: the geometry is the same bits */
    ck_assert_int_eq(memcmp(clean.R, noisy.R, sizeof(double) * 9 * 8), 0);
    ck_assert_int_eq(memcmp(clean.T, noisy.T, sizeof(double) * 3 * 8), 0);
    ck_assert_int_eq(memcmp(clean.Z, noisy.Z, sizeof(double) * 1000), 0);
    ck_assert_int_eq(memcmp(clean.normal, noisy.normal, sizeof clean.normal), 0);
    ck_assert_double_eq(clean.tau, noisy.tau);
    for (k = 0; k < n; ++k) sum += (noisy.x[k] - clean.x[k]) * f;
    mean = sum / (double)n;
    for (k = 0; k < n; ++k) {
        double d = (noisy.x[k] - clean.x[k]) * f - mean;
        ss += d * d;
    }
    sd = sqrt(ss / (double)(n - 1));
    /* 16000 samples: the std estimate has a relative spread of 0.56% */
    ck_assert_double_eq_tol(sd, 1.5, 0.03 * 1.5);
    ck_assert_double_lt(fabs(mean), 5.0 * 1.5 / sqrt((double)n));
    /* frame 0 is noisy too */
    ck_assert_double_ne(noisy.x[0], clean.x[0]);
    scene_free(&clean);
    scene_free(&noisy);
}
END_TEST

START_TEST(scene_points_in_front_under_wide_motion)
{
    /* Wide field of view, large rotations and baselines: redraws keep every
     * point in front of every camera. */
    int seed, i, p;
    for (seed = 0; seed < 20; ++seed) {
        subsfm_sb_scene_options o = options(motions[seed % 3], (uint64_t)seed);
        scene s;
        o.fov_deg = 120.0;
        o.max_rotation_deg = 40.0;
        o.tau_min = 0.8;
        o.tau_max = 0.95;
        o.np = 100;
        s = scene_alloc(o.np, o.nf);
        ck_assert_int_eq(scene_draw(&s, &o), SUBSFM_OK);
        for (i = 0; i < o.nf; ++i)
            for (p = 0; p < o.np; ++p) {
                double X[3], q[3];
                /* depth of X_p = Z_p x_p in camera i: (R^i (X_p - T^i))_z */
                X[0] = s.Z[p] * s.x[2 * p] - s.T[3 * i];
                X[1] = s.Z[p] * s.x[2 * p + 1] - s.T[3 * i + 1];
                X[2] = s.Z[p] - s.T[3 * i + 2];
                sf_mat3_apply(q, s.R + 9 * i, X);
                ck_assert_double_gt(q[2], 1e-3 * s.Z[p] * (1 - 1e-12));
            }
        scene_free(&s);
    }
}
END_TEST

START_TEST(scene_degenerate_leaves_outputs_untouched)
{
    /* Nearly 180 degrees of view and rotations up to 90 degrees: some of 1000
     * points is always behind some camera. */
    subsfm_sb_scene_options o = options(SUBSFM_MOTION_GENERAL, 3);
    scene s;
    size_t k;
    o.np = 1000;
    o.fov_deg = 179.0;
    o.max_rotation_deg = 90.0;
    o.tau_min = o.tau_max = 0.9;
    s = scene_alloc(o.np, o.nf);
    for (k = 0; k < 2 * 1000 * 8; ++k) s.x[k] = SENTINEL;
    for (k = 0; k < 9 * 8; ++k) s.R[k] = SENTINEL;
    for (k = 0; k < 3 * 8; ++k) s.T[k] = SENTINEL;
    for (k = 0; k < 1000; ++k) s.Z[k] = SENTINEL;
    s.normal[0] = s.normal[1] = s.normal[2] = SENTINEL;
    ck_assert_int_eq(scene_draw(&s, &o), SUBSFM_ERR_DEGENERATE);
    for (k = 0; k < 2 * 1000 * 8; ++k) ck_assert_double_eq(s.x[k], SENTINEL);
    for (k = 0; k < 9 * 8; ++k) ck_assert_double_eq(s.R[k], SENTINEL);
    for (k = 0; k < 3 * 8; ++k) ck_assert_double_eq(s.T[k], SENTINEL);
    for (k = 0; k < 1000; ++k) ck_assert_double_eq(s.Z[k], SENTINEL);
    for (k = 0; k < 3; ++k) ck_assert_double_eq(s.normal[k], SENTINEL);
    ck_assert_double_eq(s.tau, SENTINEL);
    scene_free(&s);
}
END_TEST

/* The status of one draw with option field `field` set to `value`, and a
 * check that the outputs stayed untouched. */
#define EXPECT_OPTION_STATUS(field, value, status)                                  \
    do {                                                                           \
        subsfm_sb_scene_options o_ = base;                                         \
        o_.field = value;                                                          \
        ck_assert_int_eq(scene_draw(&s, &o_), status);                             \
        ck_assert_double_eq(s.x[0], SENTINEL);                                     \
        ck_assert_double_eq(s.tau, SENTINEL);                                      \
    } while (0)

START_TEST(scene_statuses)
{
    subsfm_sb_scene_options base = options(SUBSFM_MOTION_PLANAR, 1), copy;
    scene s = scene_alloc(base.np, base.nf);
    double nrm[3];
    s.x[0] = SENTINEL;
    s.tau = SENTINEL;
    ck_assert_int_eq(subsfm_sb_scene_generate(NULL, s.R, s.T, s.Z, nrm, NULL, &base), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_sb_scene_generate(s.x, NULL, s.T, s.Z, nrm, NULL, &base), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_sb_scene_generate(s.x, s.R, NULL, s.Z, nrm, NULL, &base), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_sb_scene_generate(s.x, s.R, s.T, NULL, nrm, NULL, &base), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_sb_scene_generate(s.x, s.R, s.T, s.Z, nrm, NULL, NULL), SUBSFM_ERR_NULL_POINTER);
    ck_assert_double_eq(s.x[0], SENTINEL);

    EXPECT_OPTION_STATUS(struct_size, sizeof base - 1, SUBSFM_ERR_BAD_STRUCT_SIZE);
    EXPECT_OPTION_STATUS(struct_size, sizeof base + 8, SUBSFM_ERR_BAD_STRUCT_SIZE);
    EXPECT_OPTION_STATUS(struct_size, 0, SUBSFM_ERR_BAD_STRUCT_SIZE);
    EXPECT_OPTION_STATUS(np, 0, SUBSFM_ERR_BAD_SIZE);
    EXPECT_OPTION_STATUS(np, -5, SUBSFM_ERR_BAD_SIZE);
    EXPECT_OPTION_STATUS(nf, 1, SUBSFM_ERR_BAD_SIZE);
    {
        subsfm_sb_scene_options o = base;
        o.np = INT_MAX;
        o.nf = INT_MAX; /* x would need 2^66 bytes */
        ck_assert_int_eq(scene_draw(&s, &o), SUBSFM_ERR_SIZE_OVERFLOW);
    }
    EXPECT_OPTION_STATUS(motion, SUBSFM_MOTION_AUTO, SUBSFM_ERR_BAD_OPTION);
    EXPECT_OPTION_STATUS(motion, SUBSFM_MOTION_ROTATION, SUBSFM_ERR_BAD_OPTION);
    EXPECT_OPTION_STATUS(motion, -1, SUBSFM_ERR_BAD_OPTION);
    EXPECT_OPTION_STATUS(fov_deg, 0.0, SUBSFM_ERR_BAD_OPTION);
    EXPECT_OPTION_STATUS(fov_deg, 180.0, SUBSFM_ERR_BAD_OPTION);
    EXPECT_OPTION_STATUS(fov_deg, NAN, SUBSFM_ERR_BAD_OPTION);
    EXPECT_OPTION_STATUS(depth_min, 0.0, SUBSFM_ERR_BAD_OPTION);
    EXPECT_OPTION_STATUS(depth_min, 500.0, SUBSFM_ERR_BAD_OPTION);
    EXPECT_OPTION_STATUS(depth_max, INFINITY, SUBSFM_ERR_BAD_OPTION);
    EXPECT_OPTION_STATUS(depth_max, NAN, SUBSFM_ERR_BAD_OPTION);
    EXPECT_OPTION_STATUS(tau_min, -0.1, SUBSFM_ERR_BAD_OPTION);
    EXPECT_OPTION_STATUS(tau_min, 0.3, SUBSFM_ERR_BAD_OPTION);
    EXPECT_OPTION_STATUS(tau_max, 1.0, SUBSFM_ERR_BAD_OPTION);
    EXPECT_OPTION_STATUS(tau_max, NAN, SUBSFM_ERR_BAD_OPTION);
    EXPECT_OPTION_STATUS(max_rotation_deg, -1.0, SUBSFM_ERR_BAD_OPTION);
    EXPECT_OPTION_STATUS(max_rotation_deg, 90.5, SUBSFM_ERR_BAD_OPTION);
    EXPECT_OPTION_STATUS(image_size_px, 0.0, SUBSFM_ERR_BAD_OPTION);
    EXPECT_OPTION_STATUS(image_size_px, INFINITY, SUBSFM_ERR_BAD_OPTION);
    EXPECT_OPTION_STATUS(noise_px, -0.5, SUBSFM_ERR_BAD_OPTION);
    EXPECT_OPTION_STATUS(noise_px, INFINITY, SUBSFM_ERR_BAD_OPTION);
    {
        /* finite options whose noise in normalised units (noise_px / f)
         * overflows: the scene came back with Inf coordinates and SUBSFM_OK;
         * now noise_px / f <= 1e100 */
        subsfm_sb_scene_options o = base;
        o.noise_px = 1e300;
        o.image_size_px = 1e-10;
        ck_assert_int_eq(scene_draw(&s, &o), SUBSFM_ERR_BAD_OPTION);
        ck_assert_double_eq(s.x[0], SENTINEL);
        o.noise_px = 1e250;
        o.image_size_px = 500.0;
        ck_assert_int_eq(scene_draw(&s, &o), SUBSFM_ERR_BAD_OPTION);
        ck_assert_double_eq(s.x[0], SENTINEL);
        o.noise_px = 0.0; /* no noise: any image size */
        o.image_size_px = 1e-300;
        ck_assert_int_eq(scene_draw(&s, &o), SUBSFM_OK);
        s.x[0] = SENTINEL;
        s.tau = SENTINEL;
    }

    /* edges that are valid: one point, two frames, tau = 0 (pure rotation),
     * no rotation, depth_min = depth_max, tau_max just below 1 */
    {
        subsfm_sb_scene_options o = base;
        o.np = 1;
        ck_assert_int_eq(scene_draw(&s, &o), SUBSFM_OK);
        o = base;
        o.nf = 2;
        o.tau_min = o.tau_max = 0.0;
        o.max_rotation_deg = 0.0;
        o.depth_min = o.depth_max = 250.0;
        ck_assert_int_eq(scene_draw(&s, &o), SUBSFM_OK);
        ck_assert_double_eq(s.tau, 0.0);
        ck_assert_double_eq(sf_norm3(s.T + 3), 0.0);
        ck_assert_double_eq(s.Z[3], 250.0);
        ck_assert_double_eq(s.x[2 * (20 + 3)], s.x[2 * 3]); /* frame 1 = frame 0 */
        o.tau_min = o.tau_max = 0.999;
        ck_assert_int_eq(scene_draw(&s, &o), SUBSFM_OK);
    }
    /* normal and tau_out may be NULL; the options are not modified */
    copy = base;
    ck_assert_int_eq(subsfm_sb_scene_generate(s.x, s.R, s.T, s.Z, NULL, NULL, &base), SUBSFM_OK);
    ck_assert_int_eq(memcmp(&copy, &base, sizeof base), 0);
    scene_free(&s);
}
END_TEST

#ifndef SUBSFM_ASAN
START_TEST(scene_allocates_nothing)
{
    subsfm_sb_scene_options o = options(SUBSFM_MOTION_PLANAR, 9);
    scene s = scene_alloc(o.np, o.nf);
    subsfm_status st;
    long count;
    double e;
    o.noise_px = 1.0;
    /* No Check assertion between ac_reset() and ac_count(): Check allocates. */
    ac_reset();
    st = scene_draw(&s, &o);
    if (st == SUBSFM_OK) st = subsfm_rotation_error_mean(&e, s.R, s.R, o.nf);
    if (st == SUBSFM_OK) st = subsfm_depth_error(&e, s.Z, s.Z, o.np);
    count = ac_count();
    ck_assert_int_eq(st, SUBSFM_OK);
    ck_assert_int_eq(count, 0);
    scene_free(&s);
}
END_TEST
#endif

/* ---- re-projection residual --------------------------------------------------- */

/* Noise-free: the ground truth re-projects to rounding; one perturbed entry
 * moves the RMS by exactly its share, and masking it out removes it again. */
START_TEST(reprojection_rms_of_the_truth)
{
    subsfm_sb_scene_options o = options(SUBSFM_MOTION_GENERAL, 3);
    scene s = scene_alloc(o.np, o.nf);
    unsigned char vis[8 * 20];
    double rms = SENTINEL, shift = 1e-3;
    size_t k = (size_t)(2 * o.np + 5) * 2; /* frame 2, point 5, u */
    ck_assert_int_eq(scene_draw(&s, &o), SUBSFM_OK);
    ck_assert_int_eq(subsfm_reprojection_rms(&rms, s.x, NULL, s.R, s.T, s.Z, o.nf, o.np), SUBSFM_OK);
    ck_assert(rms < 1e-14);
    s.x[k] += shift;
    ck_assert_int_eq(subsfm_reprojection_rms(&rms, s.x, NULL, s.R, s.T, s.Z, o.nf, o.np), SUBSFM_OK);
    ck_assert(fabs(rms - shift / sqrt((double)((o.nf - 1) * o.np))) < 1e-12);
    memset(vis, 1, sizeof vis);
    vis[2 * o.np + 5] = 0;
    s.x[k] = NAN; /* an unobserved entry is never read */
    ck_assert_int_eq(subsfm_reprojection_rms(&rms, s.x, vis, s.R, s.T, s.Z, o.nf, o.np), SUBSFM_OK);
    ck_assert(rms < 1e-14);
    scene_free(&s);
}
END_TEST

/* The figure subsfm_sb_solve() reports as report.residual. */
START_TEST(reprojection_rms_is_the_report_residual)
{
    int m;
    for (m = 0; m < 3; ++m) {
        subsfm_sb_scene_options o = options(motions[m], 11);
        scene s = scene_alloc(o.np, o.nf);
        subsfm_sb_options so;
        subsfm_sb_report rep;
        tu_buffer ws;
        size_t bytes;
        double R[8 * 9], T[8 * 3], Z[20], rms = SENTINEL;
        o.noise_px = 1.0;
        ck_assert_int_eq(scene_draw(&s, &o), SUBSFM_OK);
        subsfm_sb_options_init(&so);
        subsfm_sb_report_init(&rep);
        ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, o.nf, o.np, &so), SUBSFM_OK);
        ws = tu_alloc(bytes, 0);
        ck_assert_int_ge(subsfm_sb_solve(R, T, Z, &rep, s.x, o.nf, o.np, NULL, &so, ws.ptr, bytes), 0);
        ck_assert_int_eq(subsfm_reprojection_rms(&rms, s.x, NULL, R, T, Z, o.nf, o.np), SUBSFM_OK);
        ck_assert(rep.residual > 1e-4);
        ck_assert(fabs(rms - rep.residual) <= 1e-12 * rep.residual);
        tu_free(&ws);
        scene_free(&s);
    }
}
END_TEST

START_TEST(reprojection_rms_statuses)
{
    subsfm_sb_scene_options o = options(SUBSFM_MOTION_GENERAL, 5);
    scene s = scene_alloc(o.np, o.nf);
    unsigned char vis[8 * 20];
    double rms = SENTINEL;
    ck_assert_int_eq(scene_draw(&s, &o), SUBSFM_OK);
    ck_assert_int_eq(subsfm_reprojection_rms(NULL, s.x, NULL, s.R, s.T, s.Z, o.nf, o.np), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_reprojection_rms(&rms, s.x, NULL, s.R, s.T, NULL, o.nf, o.np), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_reprojection_rms(&rms, s.x, NULL, s.R, s.T, s.Z, 1, o.np), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_reprojection_rms(&rms, s.x, NULL, s.R, s.T, s.Z, o.nf, 0), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_reprojection_rms(&rms, s.x, NULL, s.R, s.T, s.Z, INT_MAX, INT_MAX),
                     SUBSFM_ERR_SIZE_OVERFLOW);
    memset(vis, 1, sizeof vis);
    vis[3] = 0; /* frame 0 holds the rays */
    ck_assert_int_eq(subsfm_reprojection_rms(&rms, s.x, vis, s.R, s.T, s.Z, o.nf, o.np), SUBSFM_ERR_BAD_OPTION);
    vis[3] = 1;
    vis[o.np + 3] = 2;
    ck_assert_int_eq(subsfm_reprojection_rms(&rms, s.x, vis, s.R, s.T, s.Z, o.nf, o.np), SUBSFM_ERR_BAD_OPTION);
    memset(vis + o.np, 0, sizeof vis - (size_t)o.np);
    ck_assert_int_eq(subsfm_reprojection_rms(&rms, s.x, vis, s.R, s.T, s.Z, o.nf, o.np), SUBSFM_ERR_BAD_SIZE);
    s.Z[4] = -s.Z[4];
    ck_assert_int_eq(subsfm_reprojection_rms(&rms, s.x, NULL, s.R, s.T, s.Z, o.nf, o.np), SUBSFM_ERR_POINT_AT_INFINITY);
    s.Z[4] = NAN;
    ck_assert_int_eq(subsfm_reprojection_rms(&rms, s.x, NULL, s.R, s.T, s.Z, o.nf, o.np), SUBSFM_ERR_NONFINITE);
    ck_assert(rms == SENTINEL);
    scene_free(&s);
}
END_TEST

static Suite *eval_suite(void)
{
    Suite *s = suite_create("eval");
    TCase *tc = tcase_create("eval");
    tcase_add_test(tc, rotation_error_known_angles);
    tcase_add_test(tc, rotation_error_mean_skips_frame_0);
    tcase_add_test(tc, rotation_error_statuses);
    tcase_add_test(tc, vector_angle_known_angles);
    tcase_add_test(tc, normal_error_is_sign_invariant);
    tcase_add_test(tc, vector_measure_statuses);
    tcase_add_test(tc, outliers_on_a_constructed_table);
    tcase_add_test(tc, outliers_statuses);
    tcase_add_test(tc, scene_defaults_are_table_1);
    tcase_add_test(tc, scene_is_deterministic);
    tcase_add_test(tc, scene_geometry_is_as_promised);
    tcase_add_test(tc, scene_translation_rank_and_normal);
    tcase_add_test(tc, scene_rank_with_few_frames);
    tcase_add_test(tc, scene_noise_level_and_unchanged_geometry);
    tcase_add_test(tc, scene_points_in_front_under_wide_motion);
    tcase_add_test(tc, scene_degenerate_leaves_outputs_untouched);
    tcase_add_test(tc, scene_statuses);
    tcase_add_test(tc, reprojection_rms_of_the_truth);
    tcase_add_test(tc, reprojection_rms_is_the_report_residual);
    tcase_add_test(tc, reprojection_rms_statuses);
#ifndef SUBSFM_ASAN
    tcase_add_test(tc, scene_allocates_nothing);
#endif
    suite_add_tcase(s, tc);
    return s;
}

int main(void) { return tu_run_suite(eval_suite()); }
