/* test_refine_scenes.h - the scenes the refine suites draw (Table 1 of paper
 * 000 for the calibrated ones; random cameras around a point cloud for the
 * projective ones) and their perturbed starts. Include after testutil.h. */
#ifndef SUBSFM_TEST_REFINE_SCENES_H
#define SUBSFM_TEST_REFINE_SCENES_H

#include "core/core.h"
#include "testutil.h"
#include <math.h>
#include <string.h>

#define PI 3.14159265358979323846
#define NF 8
#define NP 20
#define FOCAL 250.0 /* Table 1: 500 px image, 90 degree field of view */

typedef struct scene {
    int nf, np;
    double x[NF * NP * 2], R[NF * 9], T[NF * 3], X[NP * 3], Z[NP], n[3];
} scene;

/* Paper 000, Table 1: points in the 90-degree pyramid at depths 100-400,
 * rotations up to 10 degrees, tau = max |T| / min Z; planar motion keeps the
 * centres in a plane through frame 0 with a random normal. */
static inline void draw_scene(scene *s, uint64_t seed, int planar, double tau, double noise_px)
{
    sf_rng g;
    double zmin = 1e300, tmax = 0.0, u[3], v[3], w[3];
    int i, p, a;
    sf_rng_seed(&g, seed);
    s->nf = NF;
    s->np = NP;
    for (p = 0; p < NP; ++p) {
        double z = sf_rng_uniform_in(&g, 100.0, 400.0);
        s->X[3 * p] = sf_rng_uniform_in(&g, -z, z);
        s->X[3 * p + 1] = sf_rng_uniform_in(&g, -z, z);
        s->X[3 * p + 2] = z;
        s->Z[p] = z;
        if (z < zmin) zmin = z;
    }
    sf_rng_unit_vector3(&g, s->n);
    sf_rng_unit_vector3(&g, w);
    sf_cross3(u, s->n, w);
    tmax = sf_norm3(u);
    for (a = 0; a < 3; ++a) u[a] /= tmax;
    tmax = 0.0;
    sf_cross3(v, s->n, u);
    sf_mat3_identity(s->R);
    for (a = 0; a < 3; ++a) s->T[a] = 0.0;
    for (i = 1; i < NF; ++i) {
        double axis[3], ang = sf_rng_uniform_in(&g, 0.0, 10.0) * PI / 180.0;
        sf_rng_unit_vector3(&g, axis);
        for (a = 0; a < 3; ++a) axis[a] *= ang;
        sf_rotation_exp(s->R + 9 * i, axis);
        if (planar) {
            double c1 = sf_rng_normal(&g), c2 = sf_rng_normal(&g);
            for (a = 0; a < 3; ++a) s->T[3 * i + a] = c1 * u[a] + c2 * v[a];
        } else {
            for (a = 0; a < 3; ++a) s->T[3 * i + a] = sf_rng_normal(&g);
        }
        if (sf_norm3(s->T + 3 * i) > tmax) tmax = sf_norm3(s->T + 3 * i);
    }
    for (i = 1; i < NF; ++i)
        for (a = 0; a < 3; ++a) s->T[3 * i + a] *= tau * zmin / tmax;
    for (i = 0; i < NF; ++i)
        for (p = 0; p < NP; ++p) {
            double d[3], Y[3];
            for (a = 0; a < 3; ++a) d[a] = s->X[3 * p + a] - s->T[3 * i + a];
            sf_mat3_apply(Y, s->R + 9 * i, d);
            s->x[2 * (i * NP + p)] = Y[0] / Y[2] + noise_px / FOCAL * sf_rng_normal(&g);
            s->x[2 * (i * NP + p) + 1] = Y[1] / Y[2] + noise_px / FOCAL * sf_rng_normal(&g);
        }
}

/* A start near the truth: rotations off by ~deg_err degrees, translations and
 * points by a relative rel_err. */
static inline void perturb(double *R, double *T, double *X, const scene *s, uint64_t seed, double deg_err,
                    double rel_err)
{
    sf_rng g;
    int i, p, a;
    sf_rng_seed(&g, seed);
    memcpy(R, s->R, sizeof s->R);
    memcpy(T, s->T, sizeof s->T);
    memcpy(X, s->X, sizeof s->X);
    for (i = 1; i < NF; ++i) {
        double w[3], Rw[9];
        for (a = 0; a < 3; ++a) w[a] = deg_err * PI / 180.0 * sf_rng_normal(&g);
        sf_rotation_exp(Rw, w);
        sf_mat3_mul(R + 9 * i, Rw, s->R + 9 * i);
        for (a = 0; a < 3; ++a) T[3 * i + a] += rel_err * sf_norm3(s->T + 3 * i) * sf_rng_normal(&g);
    }
    for (p = 0; p < NP; ++p)
        for (a = 0; a < 3; ++a) X[3 * p + a] += rel_err * s->X[3 * p + 2] * sf_rng_normal(&g);
}

static inline double rotation_error_deg(const double *Rt, const double *Re, int nf)
{
    double m = 0.0, D[9];
    int i;
    for (i = 1; i < nf; ++i) {
        sf_mat3_mul_a_bt(D, Rt + 9 * i, Re + 9 * i);
        m += sf_rotation_angle(D) * 180.0 / PI;
    }
    return m / (nf - 1);
}

#define PM 6
#define PN 20

typedef struct pscene {
    double u[PM * PN * 2], P[PM * 12], X[4 * PN];
} pscene;

/* Cameras K [R | -R c] (f = 500 px, principal point (320, 240)) around a
 * cloud of points at distance ~6, pixel noise of noise_px. */
static inline void draw_projective(pscene *s, uint64_t seed, double noise_px)
{
    sf_rng g;
    int i, j, a, b;
    sf_rng_seed(&g, seed);
    for (j = 0; j < PN; ++j) {
        for (a = 0; a < 3; ++a) s->X[a * PN + j] = sf_rng_uniform_in(&g, -1.0, 1.0) + (a == 2 ? 6.0 : 0.0);
        s->X[3 * PN + j] = 1.0;
    }
    for (i = 0; i < PM; ++i) {
        double w[3], R[9], c[3], K[9] = { 500, 0, 320, 0, 500, 240, 0, 0, 1 }, KR[9], t[3];
        for (a = 0; a < 3; ++a) w[a] = 0.15 * sf_rng_normal(&g);
        for (a = 0; a < 3; ++a) c[a] = i == 0 ? 0.0 : sf_rng_uniform_in(&g, -1.5, 1.5);
        sf_rotation_exp(R, w);
        sf_mat3_mul(KR, K, R);
        sf_mat3_apply(t, KR, c);
        for (a = 0; a < 3; ++a) {
            for (b = 0; b < 3; ++b) s->P[12 * i + 4 * a + b] = KR[3 * a + b];
            s->P[12 * i + 4 * a + 3] = -t[a];
        }
    }
    for (i = 0; i < PM; ++i)
        for (j = 0; j < PN; ++j) {
            double y[3];
            for (a = 0; a < 3; ++a) {
                y[a] = 0.0;
                for (b = 0; b < 4; ++b) y[a] += s->P[12 * i + 4 * a + b] * s->X[b * PN + j];
            }
            s->u[2 * (i * PN + j)] = y[0] / y[2] + noise_px * sf_rng_normal(&g);
            s->u[2 * (i * PN + j) + 1] = y[1] / y[2] + noise_px * sf_rng_normal(&g);
        }
}

static inline void perturb_projective(double *P, double *X, const pscene *s, uint64_t seed, double rel)
{
    sf_rng g;
    int k;
    sf_rng_seed(&g, seed);
    memcpy(P, s->P, sizeof s->P);
    memcpy(X, s->X, sizeof s->X);
    for (k = 12; k < PM * 12; ++k) P[k] += rel * 500.0 * sf_rng_normal(&g);
    for (k = 0; k < 4 * PN; ++k) X[k] += rel * 3.0 * sf_rng_normal(&g);
}

typedef struct proj_out {
    double P[PM * 12], X[4 * PN], hist[1001];
    subsfm_refine_report rep;
} proj_out;

static inline int solve_projective(proj_out *o, const double *u, const double *P, const double *X,
                            const subsfm_refine_options *opts)
{
    size_t sz = 0;
    tu_buffer ws;
    int st;
    ck_assert_int_eq(subsfm_refine_projective_workspace_size(&sz, PM, PN, opts), SUBSFM_OK);
    ws = tu_alloc(sz, 0);
    subsfm_refine_report_init(&o->rep);
    st = subsfm_refine_projective_solve(o->P, o->X, &o->rep, o->hist, u, P, X, PM, PN, opts, ws.ptr, sz);
    tu_free(&ws);
    return st;
}

#endif
