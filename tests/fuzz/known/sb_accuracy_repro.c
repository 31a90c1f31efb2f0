/*
 * sb_accuracy_repro.c - the known violations of subsfm_sb_solve's accuracy
 * contract (include/subsfm.h, SUBSFM_SB_OK_RESIDUAL_FACTOR): SUBSFM_OK with
 * report->residual above 4 report->noise_level. From the reliability review
 * of 2026-12-19 (D1: motion AUTO falls back to a type that does not fit when
 * the general solver fails; D2: collinear points). Issue 11 fixes them; until
 * then make check-fuzz counts such results and enforces the bound only with
 * SUBSFM_FUZZ_SB_ACCURACY=1. Build and run from the repository root:
 *   cc -std=c99 -Iinclude tests/fuzz/known/sb_accuracy_repro.c build/libsubsfm.a \
 *      $(pkg-config --libs lapacke blas) -lm -o /tmp/repro && OPENBLAS_NUM_THREADS=1 /tmp/repro
 * Exit status: the number of cases that still break the contract.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include "subsfm.h"

enum { NF = 8, NP = 20 };

static int report(const char *name, const double *x)
{
    double R[NF * 9], T[NF * 3], Z[NP];
    subsfm_sb_report rep;
    size_t bytes;
    void *ws;
    int st, broken;
    subsfm_sb_workspace_size(&bytes, NF, NP, NULL);
    ws = malloc(bytes);
    subsfm_sb_report_init(&rep);
    st = subsfm_sb_solve(R, T, Z, &rep, x, NF, NP, NULL, NULL, ws, bytes);
    free(ws);
    broken = st == SUBSFM_OK && rep.noise_level > 0.0 &&
             !(rep.residual <= SUBSFM_SB_OK_RESIDUAL_FACTOR * rep.noise_level);
    printf("%-40s status %d residual %.3g noise_level %.3g ratio %.3g: %s\n", name, st, rep.residual,
           rep.noise_level, rep.noise_level > 0.0 ? rep.residual / rep.noise_level : 0.0,
           broken ? "BREAKS the contract" : "holds");
    return broken;
}

/* D1: the library's generator, tau 0.5-0.9, seed 1 (tau 0.748), noise-free. */
static int d1(void)
{
    double x[NF * NP * 2], Rt[NF * 9], Tt[NF * 3], Zt[NP];
    subsfm_sb_scene_options so;
    subsfm_sb_scene_options_init(&so);
    so.tau_min = 0.5;
    so.tau_max = 0.9;
    so.seed = 1;
    subsfm_sb_scene_generate(x, Rt, Tt, Zt, NULL, NULL, &so);
    return report("D1 generator tau 0.748 seed 1", x);
}

static void rotation(double R[9], double ax, double ay, double az, double ang)
{
    const double n = sqrt(ax * ax + ay * ay + az * az), k[3] = { ax / n, ay / n, az / n };
    const double c = cos(ang), s = sin(ang), v = 1 - c;
    R[0] = c + k[0] * k[0] * v; R[1] = k[0] * k[1] * v - k[2] * s; R[2] = k[0] * k[2] * v + k[1] * s;
    R[3] = k[1] * k[0] * v + k[2] * s; R[4] = c + k[1] * k[1] * v; R[5] = k[1] * k[2] * v - k[0] * s;
    R[6] = k[2] * k[0] * v - k[1] * s; R[7] = k[2] * k[1] * v + k[0] * s; R[8] = c + k[2] * k[2] * v;
}

/* D2: 20 points on one 3-D line, 8 frames, rotations up to 8 degrees, noise-free. */
static int d2(void)
{
    double X[NP][3], Rt[9], x[NF * NP * 2];
    int i, p, k;
    for (p = 0; p < NP; ++p) {
        const double t = -0.9 + 0.09 * p;
        X[p][0] = 0.5 + t; X[p][1] = -0.2 + 0.7 * t; X[p][2] = 2.5 + 0.8 * t;
    }
    for (i = 0; i < NF; ++i) {
        const double T[3] = { i ? 0.3 * cos(1.3 * i) : 0, i ? 0.3 * sin(0.7 * i) : 0, i ? 0.1 * cos(2.1 * i) : 0 };
        rotation(Rt, 1 + i, 2 - i, 0.5 * i, i == 0 ? 0 : 0.02 * i);
        for (p = 0; p < NP; ++p) { /* equation (1) */
            const double d[3] = { X[p][0] - T[0], X[p][1] - T[1], X[p][2] - T[2] };
            double y[3];
            for (k = 0; k < 3; ++k) y[k] = Rt[3 * k] * d[0] + Rt[3 * k + 1] * d[1] + Rt[3 * k + 2] * d[2];
            x[(i * NP + p) * 2] = y[0] / y[2];
            x[(i * NP + p) * 2 + 1] = y[1] / y[2];
        }
    }
    return report("D2 collinear points", x);
}

/* F1, F2: check-fuzz inputs 31e88bb6 and 82d2801c of 10abc2f (seed 1, 60 s):
 * a clean noise-free generator scene, general motion, 6 frames x 20 points,
 * tau 0.05 / 0.13, seed 0, solved with motion = PLANAR forced (the paper's
 * path: OK, residual 681 x / 277 x its own noise level). */
static int forced_planar(double tau)
{
    enum { F = 6 };
    double x[F * NP * 2], Rt[F * 9], Tt[F * 3], Zt[NP], R[F * 9], T[F * 3], Z[NP];
    subsfm_sb_scene_options so;
    subsfm_sb_options o;
    subsfm_sb_report rep;
    size_t bytes;
    void *ws;
    int st, broken;
    subsfm_sb_scene_options_init(&so);
    so.nf = F;
    so.np = NP;
    so.motion = SUBSFM_MOTION_GENERAL;
    so.tau_min = so.tau_max = tau;
    so.noise_px = 0.0;
    so.seed = 0;
    subsfm_sb_scene_generate(x, Rt, Tt, Zt, NULL, NULL, &so);
    subsfm_sb_options_init(&o);
    o.motion = SUBSFM_MOTION_PLANAR;
    subsfm_sb_workspace_size(&bytes, F, NP, &o);
    ws = malloc(bytes);
    subsfm_sb_report_init(&rep);
    st = subsfm_sb_solve(R, T, Z, &rep, x, F, NP, NULL, &o, ws, bytes);
    free(ws);
    broken = st == SUBSFM_OK && rep.noise_level > 0.0 &&
             !(rep.residual <= SUBSFM_SB_OK_RESIDUAL_FACTOR * rep.noise_level);
    printf("F forced planar on general, tau %-13.2f status %d residual %.3g noise_level %.3g ratio %.3g: %s\n", tau,
           st, rep.residual, rep.noise_level, rep.noise_level > 0.0 ? rep.residual / rep.noise_level : 0.0,
           broken ? "BREAKS the contract" : "holds");
    return broken;
}

int main(void)
{
    return d1() + d2() + forced_planar(0.05) + forced_planar(0.13);
}
