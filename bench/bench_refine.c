/* bench_refine.c - wall time of the refinement in C (no Python), and how it grows with
 * the number of points: calibrated (general and planar) on paper-000 scenes from
 * subsfm_sb_scene_generate (Table 1 settings, 1 px noise, refined from the ground truth,
 * i.e. the paper's "optimal" algorithm), projective on random cameras around a point
 * cloud (1 px). Prints Markdown. Run with OPENBLAS_NUM_THREADS=1. Argument "quick": fewer
 * repetitions. */
#define _POSIX_C_SOURCE 200112L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "subsfm.h"
#include "bench_util.h"

static double now(void) { return clock_s(CLOCK_MONOTONIC); }

static void calibrated(int np, int nf, int planar, int reps)
{
    subsfm_sb_scene_options so;
    subsfm_refine_options ro;
    subsfm_refine_report rep;
    size_t ws_size = 0;
    double *x = malloc(sizeof(double) * 2 * nf * np), *R = malloc(sizeof(double) * 9 * nf),
           *T = malloc(sizeof(double) * 3 * nf), *Z = malloc(sizeof(double) * np),
           *Ro = malloc(sizeof(double) * 9 * nf), *To = malloc(sizeof(double) * 3 * nf),
           *Zo = malloc(sizeof(double) * np), n[3], t0, best = 1e300;
    void *ws;
    int k, st = 0;
    subsfm_sb_scene_options_init(&so);
    so.np = np;
    so.nf = nf;
    so.motion = planar ? SUBSFM_MOTION_PLANAR : SUBSFM_MOTION_GENERAL;
    so.noise_px = 1.0;
    so.seed = 7;
    if (subsfm_sb_scene_generate(x, R, T, Z, n, NULL, &so) != SUBSFM_OK) { printf("scene failed\n"); exit(1); }
    subsfm_refine_options_init(&ro);
    ro.planar = planar;
    ro.focal_px = 250.0;
    subsfm_refine_workspace_size(&ws_size, nf, np, &ro);
    ws = aligned(ws_size);
    subsfm_refine_report_init(&rep);
    for (k = 0; k < reps; ++k) {
        t0 = now();
        st = subsfm_refine_solve(Ro, To, Zo, NULL, NULL, &rep, NULL, x, R, T, Z, NULL, planar ? n : NULL,
                                 nf, np, &ro, ws, ws_size);
        t0 = now() - t0;
        if (t0 < best) best = t0;
    }
    printf("| calibrated %s | %d x %d | %d | %d | %.3f | %.1f | %.3f | %.2f |\n",
           planar ? "planar" : "general", np, nf, st, rep.iterations, best * 1e3,
           best * 1e6 / (rep.iterations > 0 ? rep.iterations : 1),
           250.0 * sqrt(rep.final_cost / (nf * np)), ws_size / 1048576.0);
    free(x); free(R); free(T); free(Z); free(Ro); free(To); free(Zo); free(ws);
}

/* Uniform in [0, 1) from a 64-bit LCG: the bench only needs repeatable numbers. */
static double uni(unsigned long long *s)
{
    *s = *s * 6364136223846793005ULL + 1442695040888963407ULL;
    return (double)(*s >> 11) / 9007199254740992.0;
}

static double gauss(unsigned long long *s)
{
    double u = uni(s) + 1e-300, v = uni(s);
    return sqrt(-2.0 * log(u)) * cos(6.283185307179586 * v);
}

static void projective(int n, int m, int reps)
{
    unsigned long long seed = 11;
    double *u = malloc(sizeof(double) * 2 * m * n), *P = malloc(sizeof(double) * 12 * m),
           *X = malloc(sizeof(double) * 4 * n), *Po = malloc(sizeof(double) * 12 * m),
           *Xo = malloc(sizeof(double) * 4 * n), t0, best = 1e300;
    subsfm_refine_report rep;
    size_t ws_size = 0;
    void *ws;
    int i, j, a, b, k, st = 0;
    for (j = 0; j < n; ++j) {
        for (a = 0; a < 3; ++a) X[a * n + j] = 400.0 * uni(&seed) - 200.0;
        X[3 * n + j] = 1.0;
    }
    for (i = 0; i < m; ++i) {
        /* P = K [R | (0, 0, 2000)], R a small random rotation (first order plus Gram-Schmidt) */
        double w[3], Rm[9], K[9] = { 1000, 0, 320, 0, 1000, 240, 0, 0, 1 };
        for (a = 0; a < 3; ++a) w[a] = 0.3 * gauss(&seed);
        {
            double c = cos(sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])), th = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
            double s = sin(th), kx = w[0] / th, ky = w[1] / th, kz = w[2] / th, v = 1 - c;
            Rm[0] = c + kx * kx * v; Rm[1] = kx * ky * v - kz * s; Rm[2] = kx * kz * v + ky * s;
            Rm[3] = ky * kx * v + kz * s; Rm[4] = c + ky * ky * v; Rm[5] = ky * kz * v - kx * s;
            Rm[6] = kz * kx * v - ky * s; Rm[7] = kz * ky * v + kx * s; Rm[8] = c + kz * kz * v;
        }
        for (a = 0; a < 3; ++a) {
            for (b = 0; b < 3; ++b)
                P[12 * i + 4 * a + b] = K[3 * a] * Rm[b] + K[3 * a + 1] * Rm[3 + b] + K[3 * a + 2] * Rm[6 + b];
            P[12 * i + 4 * a + 3] = K[3 * a + 2] * 2000.0;
        }
    }
    for (i = 0; i < m; ++i)
        for (j = 0; j < n; ++j) {
            double y[3];
            for (a = 0; a < 3; ++a) {
                y[a] = 0.0;
                for (b = 0; b < 4; ++b) y[a] += P[12 * i + 4 * a + b] * X[b * n + j];
            }
            u[2 * (i * n + j)] = y[0] / y[2] + gauss(&seed);
            u[2 * (i * n + j) + 1] = y[1] / y[2] + gauss(&seed);
        }
    subsfm_refine_projective_workspace_size(&ws_size, m, n, NULL);
    ws = aligned(ws_size);
    subsfm_refine_report_init(&rep);
    for (k = 0; k < reps; ++k) {
        t0 = now();
        st = subsfm_refine_projective_solve(Po, Xo, &rep, NULL, u, P, X, m, n, NULL, ws, ws_size);
        t0 = now() - t0;
        if (t0 < best) best = t0;
    }
    printf("| projective | %d x %d | %d | %d | %.3f | %.1f | %.3f | %.2f |\n", n, m, st, rep.iterations,
           best * 1e3, best * 1e6 / (rep.iterations > 0 ? rep.iterations : 1),
           sqrt(rep.final_cost / (2.0 * m * n - 3.0 * n - 11.0 * m + 15.0)), ws_size / 1048576.0);
    free(u); free(P); free(X); free(Po); free(Xo); free(ws);
}

int main(int argc, char **argv)
{
    int quick = argc > 1 && strcmp(argv[1], "quick") == 0;
    int r = quick ? 2 : 20;
    printf("Refinement in C, best of %d runs, started from the ground truth with 1 px noise "
           "(calibrated: subsfm_sb_scene_generate, Table 1 settings, f = 250 px; projective: "
           "points in a 400-unit box, cameras 2000 away, f = 1000 px). Cost per iteration "
           "grows as np (nf c^2), c the camera unknowns.\n\n", r);
    printf("| problem | points x frames | status | iterations | ms | us / iteration | rms px (calibrated) or sigma-hat px (projective) | workspace MB |\n");
    printf("|---|---|---|---|---|---|---|---|\n");
    calibrated(20, 8, 0, r);
    calibrated(20, 8, 1, r);
    calibrated(100, 8, 0, r);
    calibrated(1000, 8, 0, quick ? 1 : 5);
    calibrated(10000, 8, 0, 1);
    calibrated(1000, 30, 0, 1);
    projective(30, 10, r);
    projective(100, 10, r);
    projective(1000, 10, quick ? 1 : 3);
    projective(1000, 30, 1);
    return 0;
}
