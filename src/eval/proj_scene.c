/* proj_scene.c - scene generator of paper 001, sections 5.1 (independent
 * random views) and 5.2 (parameters varying slowly through random Fourier
 * coefficients). */
#include "core/core.h"
#include <math.h>
#include <string.h>

#define PROJ_SCENE_HARMONICS 3
#define PROJ_SCENE_PI 3.14159265358979323846

void subsfm_proj_scene_options_init(subsfm_proj_scene_options *opts)
{
    if (opts == NULL) return;
    opts->struct_size = sizeof(*opts);
    opts->n = 15;
    opts->m = 10;
    opts->slowly_varying = 0;
    opts->box_side = 400.0;
    opts->distance = 2000.0;
    opts->focal_mean = 1000.0;
    opts->focal_std = 100.0;
    opts->skew_mean = 0.0;
    opts->skew_std = 0.2;
    opts->aspect_mean = 1.0;
    opts->aspect_std = 0.2;
    opts->pp_mean = 0.0;
    opts->pp_std = 10.0;
    opts->step_deg = 2.0;
    opts->noise_px = 0.0;
    opts->seed = 0;
}

/* Every real option is at most this in magnitude, so that the products that
 * make the pixels (K, the cube, the noise) stay far from overflow. */
#define PROJ_SCENE_MAX_MAGNITUDE 1e100

static int bounded(double v) { return fabs(v) <= PROJ_SCENE_MAX_MAGNITUDE; } /* false for NaN */
static int bounded_nonneg(double v) { return bounded(v) && v >= 0.0; }

static subsfm_status check_options(const subsfm_proj_scene_options *o)
{
    if (o->struct_size != sizeof(*o)) return SUBSFM_ERR_BAD_STRUCT_SIZE;
    if (o->n < 1 || o->m < 1 || (double)o->n * o->m * 12.0 > 4e18) return SUBSFM_ERR_BAD_SIZE;
    if ((o->slowly_varying != 0 && o->slowly_varying != 1) || !(o->box_side > 0.0) ||
        !bounded(o->box_side) || !bounded(o->distance) ||
        !(o->distance > 0.5 * sqrt(3.0) * o->box_side) || !bounded(o->focal_mean) ||
        !bounded_nonneg(o->focal_std) || !bounded(o->skew_mean) || !bounded_nonneg(o->skew_std) ||
        !bounded(o->aspect_mean) || !bounded_nonneg(o->aspect_std) || !bounded(o->pp_mean) ||
        !bounded_nonneg(o->pp_std) || !bounded_nonneg(o->step_deg) || !bounded_nonneg(o->noise_px))
        return SUBSFM_ERR_BAD_OPTION;
    return SUBSFM_OK;
}

/* A uniformly random rotation (normalised Gaussian quaternion). */
static void random_rotation(double R[9], sf_rng *rng)
{
    double q[4], s = 0.0, a, b, c, d;
    int k;
    do {
        s = 0.0;
        for (k = 0; k < 4; ++k) { q[k] = sf_rng_normal(rng); s += q[k] * q[k]; }
    } while (!(s > 1e-12));
    s = sqrt(s);
    a = q[0] / s; b = q[1] / s; c = q[2] / s; d = q[3] / s;
    R[0] = a * a + b * b - c * c - d * d; R[1] = 2 * (b * c - a * d);         R[2] = 2 * (b * d + a * c);
    R[3] = 2 * (b * c + a * d);         R[4] = a * a - b * b + c * c - d * d; R[5] = 2 * (c * d - a * b);
    R[6] = 2 * (b * d - a * c);         R[7] = 2 * (c * d + a * b);         R[8] = a * a - b * b - c * c + d * d;
}

/* Intrinsics K = [gamma f, s f, x0; 0, f, y0; 0, 0, 1] (paper 001, (1)). */
static void intrinsics(double K[9], double f, double skew, double aspect, double x0, double y0)
{
    K[0] = aspect * f; K[1] = skew * f; K[2] = x0;
    K[3] = 0.0;        K[4] = f;        K[5] = y0;
    K[6] = 0.0;        K[7] = 0.0;      K[8] = 1.0;
}

/* One smooth random curve g over the m images: PROJ_SCENE_HARMONICS harmonics
 * of a period of 2m images with coefficients N(0, 1/h), scaled to unit rms
 * around its mean (section 5.2's "a few numbers used as Fourier coefficients"). */
typedef struct fourier { double a[PROJ_SCENE_HARMONICS], b[PROJ_SCENE_HARMONICS], scale; } fourier;

static double fourier_raw(const fourier *f, double t)
{
    double v = 0.0;
    int h;
    for (h = 0; h < PROJ_SCENE_HARMONICS; ++h)
        v += f->a[h] * cos((h + 1) * PROJ_SCENE_PI * t) + f->b[h] * sin((h + 1) * PROJ_SCENE_PI * t);
    return v;
}

static void fourier_draw(fourier *f, sf_rng *rng, int m)
{
    int h, i;
    double mean = 0.0, ss = 0.0;
    for (h = 0; h < PROJ_SCENE_HARMONICS; ++h) {
        f->a[h] = sf_rng_normal(rng) / (h + 1);
        f->b[h] = sf_rng_normal(rng) / (h + 1);
    }
    for (i = 0; i < m; ++i) mean += fourier_raw(f, (double)i / m);
    mean /= m;
    for (i = 0; i < m; ++i) { double d = fourier_raw(f, (double)i / m) - mean; ss += d * d; }
    f->scale = (m > 1 && ss > 0.0) ? 1.0 / sqrt(ss / m) : 1.0;
}

static double fourier_eval(const fourier *f, int i, int m) { return f->scale * fourier_raw(f, (double)i / m); }

subsfm_status subsfm_proj_scene_generate(double *u, double *P, double *X,
                                         const subsfm_proj_scene_options *opts)
{
    subsfm_status st;
    sf_rng rng;
    int i, j, k, m, n;
    double half, R0[9];
    fourier fw[3], fi[5];
    double wscale = 1.0;
    if (u == NULL || opts == NULL) return SUBSFM_ERR_NULL_POINTER;
    if ((st = check_options(opts)) != SUBSFM_OK) return st;
    m = opts->m;
    n = opts->n;
    sf_rng_seed(&rng, opts->seed);
    half = 0.5 * opts->box_side;
    if (opts->slowly_varying) {
        for (k = 0; k < 3; ++k) fourier_draw(&fw[k], &rng, m);
        for (k = 0; k < 5; ++k) fourier_draw(&fi[k], &rng, m);
        random_rotation(R0, &rng);
        /* scale the rotation vector so that its rms change per image is step_deg */
        if (m > 1) {
            double ss = 0.0;
            for (i = 0; i + 1 < m; ++i)
                for (k = 0; k < 3; ++k) {
                    double d = fourier_eval(&fw[k], i + 1, m) - fourier_eval(&fw[k], i, m);
                    ss += d * d;
                }
            ss = sqrt(ss / (m - 1));
            wscale = ss > 0.0 ? (opts->step_deg * PROJ_SCENE_PI / 180.0) / ss : 0.0;
        }
    }
    {
        /* The points are re-drawn from a saved copy of the generator (prng)
         * for every image and for X, so no storage is needed for them; the
         * camera and noise draws continue from the state after the points. */
        sf_rng prng = rng, crng;
        double pt[3];
        for (j = 0; j < n; ++j)
            for (k = 0; k < 3; ++k) sf_rng_uniform_in(&rng, -half, half);
        crng = rng;
        for (i = 0; i < m; ++i) {
            double R[9], K[9], KR[9], Pi[12];
            double f, s, g, x0, y0;
            if (opts->slowly_varying) {
                double w[3], Rw[9];
                for (k = 0; k < 3; ++k) w[k] = wscale * fourier_eval(&fw[k], i, m);
                sf_rotation_exp(Rw, w);
                sf_mat3_mul(R, Rw, R0);
                f = opts->focal_mean + opts->focal_std * fourier_eval(&fi[0], i, m);
                s = opts->skew_mean + opts->skew_std * fourier_eval(&fi[1], i, m);
                g = opts->aspect_mean + opts->aspect_std * fourier_eval(&fi[2], i, m);
                x0 = opts->pp_mean + opts->pp_std * fourier_eval(&fi[3], i, m);
                y0 = opts->pp_mean + opts->pp_std * fourier_eval(&fi[4], i, m);
            } else {
                random_rotation(R, &crng);
                f = opts->focal_mean + opts->focal_std * sf_rng_normal(&crng);
                s = opts->skew_mean + opts->skew_std * sf_rng_normal(&crng);
                g = opts->aspect_mean + opts->aspect_std * sf_rng_normal(&crng);
                x0 = opts->pp_mean + opts->pp_std * sf_rng_normal(&crng);
                y0 = opts->pp_mean + opts->pp_std * sf_rng_normal(&crng);
            }
            intrinsics(K, f, s, g, x0, y0);
            sf_mat3_mul(KR, K, R);
            /* P_i = K [R | (0, 0, distance)]: the object rotated by R, seen from
             * `distance` along the optical axis */
            for (k = 0; k < 3; ++k) {
                Pi[k * 4 + 0] = KR[k * 3 + 0];
                Pi[k * 4 + 1] = KR[k * 3 + 1];
                Pi[k * 4 + 2] = KR[k * 3 + 2];
                Pi[k * 4 + 3] = K[k * 3 + 2] * opts->distance;
            }
            {
                sf_rng p2 = prng;
                for (j = 0; j < n; ++j) {
                    double x[3];
                    int r;
                    for (k = 0; k < 3; ++k) pt[k] = sf_rng_uniform_in(&p2, -half, half);
                    for (r = 0; r < 3; ++r)
                        x[r] = Pi[r * 4] * pt[0] + Pi[r * 4 + 1] * pt[1] + Pi[r * 4 + 2] * pt[2] + Pi[r * 4 + 3];
                    u[((size_t)i * n + j) * 2] = x[0] / x[2] + opts->noise_px * sf_rng_normal(&crng);
                    u[((size_t)i * n + j) * 2 + 1] = x[1] / x[2] + opts->noise_px * sf_rng_normal(&crng);
                }
            }
            if (P) memcpy(P + (size_t)i * 12, Pi, sizeof Pi);
        }
        if (X) {
            sf_rng p2 = prng;
            for (j = 0; j < n; ++j) {
                for (k = 0; k < 3; ++k) X[(size_t)k * n + j] = sf_rng_uniform_in(&p2, -half, half);
                X[(size_t)3 * n + j] = 1.0;
            }
        }
    }
    return SUBSFM_OK;
}
