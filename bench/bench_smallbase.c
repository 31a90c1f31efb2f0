/* bench_smallbase.c - speed and memory of subsfm_sb_solve from C (no Python): median
 * solve time and workspace for 20 points x 8 frames (paper 000 Table 1) and 100 x 10,
 * general motion, tau 0.1-0.2, at 0 and 1 px of noise, motion forced and automatic.
 * Wall time (CLOCK_MONOTONIC) and the thread's CPU time (CLOCK_THREAD_CPUTIME_ID, less
 * sensitive to a loaded machine) are both printed. Prints Markdown. Run with
 * OPENBLAS_NUM_THREADS=1. Argument "quick": fewer scenes. */
#define _POSIX_C_SOURCE 200112L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "subsfm.h"
#include "bench_util.h"

static void row(int np, int nf, double noise, int motion, int scenes)
{
    size_t nx = (size_t)nf * np * 2, bytes = 0;
    double *x = malloc(sizeof(double) * nx), *R = malloc(sizeof(double) * 9 * nf);
    double *T = malloc(sizeof(double) * 3 * nf), *Z = malloc(sizeof(double) * np);
    double *Re = malloc(sizeof(double) * 9 * nf), *Te = malloc(sizeof(double) * 3 * nf);
    double *Ze = malloc(sizeof(double) * np);
    double *wall = malloc(sizeof(double) * scenes), *cpu = malloc(sizeof(double) * scenes);
    double iters = 0.0;
    int s, ok = 0, conv = 0;
    void *ws;
    subsfm_sb_options o;
    subsfm_sb_options_init(&o);
    o.motion = motion;
    subsfm_sb_workspace_size(&bytes, nf, np, &o);
    ws = aligned(bytes);
    for (s = 0; s < scenes; ++s) {
        subsfm_sb_scene_options so;
        subsfm_sb_report rep;
        double w0, c0;
        int reps, k, st = 0;
        subsfm_sb_scene_options_init(&so);
        so.np = np;
        so.nf = nf;
        so.tau_min = 0.1;
        so.tau_max = 0.2;
        so.noise_px = noise;
        so.seed = 7000 + (uint64_t)s;
        subsfm_sb_scene_generate(x, R, T, Z, NULL, NULL, &so);
        subsfm_sb_report_init(&rep);
        subsfm_sb_solve(Re, Te, Ze, &rep, x, nf, np, NULL, &o, ws, bytes); /* warm-up */
        reps = np <= 20 ? 5 : 1;
        w0 = clock_s(CLOCK_MONOTONIC);
        c0 = clock_s(CLOCK_THREAD_CPUTIME_ID);
        for (k = 0; k < reps; ++k) st = subsfm_sb_solve(Re, Te, Ze, &rep, x, nf, np, NULL, &o, ws, bytes);
        wall[s] = (clock_s(CLOCK_MONOTONIC) - w0) / reps;
        cpu[s] = (clock_s(CLOCK_THREAD_CPUTIME_ID) - c0) / reps;
        ok += st >= 0;
        conv += rep.converged;
        iters += rep.iterations;
    }
    qsort(wall, scenes, sizeof(double), cmp_double);
    qsort(cpu, scenes, sizeof(double), cmp_double);
    printf("| %d x %d | %.1f | %s | %.0f | %.0f | %.1f | %d/%d | %zu (%.1f KiB) |\n", np, nf, noise,
           motion == SUBSFM_MOTION_AUTO ? "auto" : "general", wall[scenes / 2] * 1e6,
           cpu[scenes / 2] * 1e6, iters / scenes, conv, scenes, bytes, bytes / 1024.0);
    (void)ok;
    free(x); free(R); free(T); free(Z); free(Re); free(Te); free(Ze); free(wall); free(cpu); free(ws);
}

int main(int argc, char **argv)
{
    int quick = argc > 1 && strcmp(argv[1], "quick") == 0;
    int n20 = quick ? 20 : 200, n100 = quick ? 5 : 40;
    printf("Median time of one subsfm_sb_solve (default options: tolerance 1e-9, refit_steps 1),\n"
           "general-motion scenes of the Table 1 generator, tau 0.1-0.2, one core.\n\n");
    printf("| points x frames | noise px | motion | median wall us | median CPU us | mean iterations | converged | workspace bytes |\n");
    printf("|---|---|---|---|---|---|---|---|\n");
    row(20, 8, 0.0, SUBSFM_MOTION_GENERAL, n20);
    row(20, 8, 1.0, SUBSFM_MOTION_GENERAL, n20);
    row(20, 8, 1.0, SUBSFM_MOTION_AUTO, n20);
    row(100, 10, 1.0, SUBSFM_MOTION_GENERAL, n100);
    row(100, 10, 1.0, SUBSFM_MOTION_AUTO, n100);
    return 0;
}
