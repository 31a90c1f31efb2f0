/* bench_smallbase_scale.c - how subsfm_sb_solve scales with the number of points:
 * median solve time and workspace for np = 20 ... 10^5 points x 8 frames, general
 * motion (forced), Table 1 generator (tau 0.1-0.2, 1 px), one core. Times as ratios
 * to the np = 20 time of the same run and per point (flat when the cost is linear
 * in np). Prints Markdown. Run with OPENBLAS_NUM_THREADS=1.
 * Arguments: "quick" (fewer scenes), then optionally the largest np to solve
 * (the workspace is still printed beyond it: for a dense build that cannot run 10^4). */
#define _POSIX_C_SOURCE 200112L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "subsfm.h"
#include "bench_util.h"

typedef struct result { double wall, cpu, iters, err[3]; int ok, scenes; } result;

static result run(int np, int nf, int scenes, size_t bytes)
{
    size_t nx = (size_t)nf * np * 2;
    double *x = malloc(sizeof(double) * nx), *R = malloc(sizeof(double) * 9 * nf);
    double *T = malloc(sizeof(double) * 3 * nf), *Z = malloc(sizeof(double) * np);
    double *Re = malloc(sizeof(double) * 9 * nf), *Te = malloc(sizeof(double) * 3 * nf);
    double *Ze = malloc(sizeof(double) * np);
    double *wall = malloc(sizeof(double) * scenes), *cpu = malloc(sizeof(double) * scenes);
    void *ws = aligned(bytes);
    result out;
    int s;
    subsfm_sb_options o;
    memset(&out, 0, sizeof out);
    subsfm_sb_options_init(&o);
    o.motion = SUBSFM_MOTION_GENERAL;
    for (s = 0; s < scenes; ++s) {
        subsfm_sb_scene_options so;
        subsfm_sb_report rep;
        double w0, c0, e[3];
        int st;
        subsfm_sb_scene_options_init(&so);
        so.np = np;
        so.nf = nf;
        so.tau_min = 0.1;
        so.tau_max = 0.2;
        so.noise_px = 1.0;
        so.seed = 9000 + (uint64_t)s;
        subsfm_sb_scene_generate(x, R, T, Z, NULL, NULL, &so);
        subsfm_sb_report_init(&rep);
        if (s == 0) subsfm_sb_solve(Re, Te, Ze, &rep, x, nf, np, NULL, &o, ws, bytes); /* warm-up */
        w0 = clock_s(CLOCK_MONOTONIC);
        c0 = clock_s(CLOCK_THREAD_CPUTIME_ID);
        st = subsfm_sb_solve(Re, Te, Ze, &rep, x, nf, np, NULL, &o, ws, bytes);
        wall[s] = clock_s(CLOCK_MONOTONIC) - w0;
        cpu[s] = clock_s(CLOCK_THREAD_CPUTIME_ID) - c0;
        if (st < 0) continue;
        subsfm_rotation_error_mean(&e[0], R, Re, nf);
        subsfm_translation_error(&e[1], T, Te, nf);
        subsfm_depth_error(&e[2], Z, Ze, np);
        out.err[0] += e[0];
        out.err[1] += e[1];
        out.err[2] += e[2];
        out.iters += rep.iterations;
        ++out.ok;
    }
    qsort(wall, scenes, sizeof(double), cmp_double);
    qsort(cpu, scenes, sizeof(double), cmp_double);
    out.wall = wall[scenes / 2];
    out.cpu = cpu[scenes / 2];
    out.scenes = scenes;
    if (out.ok > 0) {
        out.iters /= out.ok;
        out.err[0] /= out.ok;
        out.err[1] /= out.ok;
        out.err[2] /= out.ok;
    }
    free(x); free(R); free(T); free(Z); free(Re); free(Te); free(Ze); free(wall); free(cpu); free(ws);
    return out;
}

int main(int argc, char **argv)
{
    static const int nps[5] = { 20, 100, 1000, 10000, 100000 };
    static const int full[5] = { 100, 30, 9, 5, 3 }, fast[5] = { 10, 3, 1, 1, 1 };
    int quick = argc > 1 && strcmp(argv[1], "quick") == 0;
    long max_np = argc > 2 ? atol(argv[2]) : 100000;
    const int nf = 8;
    double base = 0.0;
    int i;
    printf("subsfm_sb_solve against the number of points: %d frames, general motion (forced), Table 1\n"
           "generator (tau 0.1-0.2, 1 px), default options, one core; median over the scenes. Ratio: the\n"
           "median CPU time over the np = 20 one of this run; per point: CPU time / np.\n\n", nf);
    printf("| points | scenes | median wall ms | median CPU ms | CPU ratio to 20 | CPU us per point | mean iterations | "
           "rotation deg | translation deg | depth %% | workspace bytes | bytes per point |\n");
    printf("|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for (i = 0; i < 5; ++i) {
        const int np = nps[i];
        size_t bytes = 0;
        subsfm_sb_options o;
        int st;
        subsfm_sb_options_init(&o);
        o.motion = SUBSFM_MOTION_GENERAL;
        st = subsfm_sb_workspace_size(&bytes, nf, np, &o);
        if (st != SUBSFM_OK) {
            printf("| %d | - | - | - | - | - | - | - | - | - | size query: %s | - |\n", np, subsfm_status_string(st));
            continue;
        }
        if (np > max_np) {
            printf("| %d | - | not run | - | - | - | - | - | - | - | %zu | %.0f |\n", np, bytes, (double)bytes / np);
            continue;
        }
        {
            result r = run(np, nf, quick ? fast[i] : full[i], bytes);
            if (i == 0) base = r.cpu;
            printf("| %d | %d | %.3f | %.3f | %.1f | %.2f | %.1f | %.4g | %.4g | %.4g | %zu | %.0f |\n", np, r.scenes,
                   r.wall * 1e3, r.cpu * 1e3, base > 0.0 ? r.cpu / base : 0.0, r.cpu * 1e6 / np, r.iters, r.err[0],
                   r.err[1], r.err[2], bytes, (double)bytes / np);
        }
    }
    return 0;
}
