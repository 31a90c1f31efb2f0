/* bench_planar.c - speed and memory of the planar methods of paper 000 (section 3) from C:
 * median solve time of each method for 20 points x 8 frames (Table 1), planar motion,
 * tau 0.1-0.2, 1 px, as a ratio to hybrid (the paper's Table 3), with the library defaults
 * and with the paper's iteration (refit_steps = 0), and the workspace of each. Wall time
 * (CLOCK_MONOTONIC) and the thread's CPU time (CLOCK_THREAD_CPUTIME_ID). Prints Markdown.
 * Run with OPENBLAS_NUM_THREADS=1. Arguments: "quick" (fewer scenes), or "profile METHOD"
 * (solve 2000 scenes, or COUNT if given as a third argument, with that method, for perf or
 * callgrind). */
#define _POSIX_C_SOURCE 200112L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "subsfm.h"
#include "bench_util.h"

#define NP 20
#define NF 8

static void make_scene(double *x, uint64_t seed)
{
    subsfm_sb_scene_options so;
    double R[NF * 9], T[NF * 3], Z[NP];
    subsfm_sb_scene_options_init(&so);
    so.np = NP;
    so.nf = NF;
    so.motion = SUBSFM_MOTION_PLANAR;
    so.tau_min = 0.1;
    so.tau_max = 0.2;
    so.noise_px = 1.0;
    so.seed = seed;
    subsfm_sb_scene_generate(x, R, T, Z, NULL, NULL, &so);
}

typedef struct timing { double wall, cpu, iters; int conv, ok; size_t bytes; } timing;

static timing time_method(int method, int refit, int scenes)
{
    double x[NF * NP * 2], Re[NF * 9], Te[NF * 3], Ze[NP];
    double *wall = malloc(sizeof(double) * scenes), *cpu = malloc(sizeof(double) * scenes);
    timing t;
    int s;
    void *ws;
    subsfm_sb_options o;
    memset(&t, 0, sizeof t);
    subsfm_sb_options_init(&o);
    o.method = method;
    if (refit >= 0) o.refit_steps = refit;
    subsfm_sb_workspace_size(&t.bytes, NF, NP, &o);
    ws = aligned(t.bytes);
    for (s = 0; s < scenes; ++s) {
        subsfm_sb_report rep;
        double w0, c0;
        int k, st = 0, reps = 3;
        make_scene(x, 9000 + (uint64_t)s);
        subsfm_sb_report_init(&rep);
        subsfm_sb_solve(Re, Te, Ze, &rep, x, NF, NP, NULL, &o, ws, t.bytes); /* warm-up */
        w0 = clock_s(CLOCK_MONOTONIC);
        c0 = clock_s(CLOCK_THREAD_CPUTIME_ID);
        for (k = 0; k < reps; ++k) st = subsfm_sb_solve(Re, Te, Ze, &rep, x, NF, NP, NULL, &o, ws, t.bytes);
        wall[s] = (clock_s(CLOCK_MONOTONIC) - w0) / reps;
        cpu[s] = (clock_s(CLOCK_THREAD_CPUTIME_ID) - c0) / reps;
        t.ok += st >= 0;
        t.conv += rep.converged;
        t.iters += rep.iterations;
    }
    qsort(wall, scenes, sizeof(double), cmp_double);
    qsort(cpu, scenes, sizeof(double), cmp_double);
    t.wall = wall[scenes / 2];
    t.cpu = cpu[scenes / 2];
    t.iters /= scenes;
    free(wall);
    free(cpu);
    free(ws);
    return t;
}

static const struct { const char *name; int method; double paper_s; } methods[] = {
    { "linear motion", SUBSFM_SB_METHOD_LINEAR_MOTION, 0.11 },
    { "intersection", SUBSFM_SB_METHOD_INTERSECTION, 0.21 },
    { "multiple b", SUBSFM_SB_METHOD_MULTIPLE_B, 0.44 },
    { "single b", SUBSFM_SB_METHOD_SINGLE_B, 0.0 },
    { "hybrid", SUBSFM_SB_METHOD_HYBRID, 0.20 },
};
#define NMETHODS 5

static void table(int refit, int scenes, const char *title)
{
    timing t[NMETHODS];
    int i;
    for (i = 0; i < NMETHODS; ++i) t[i] = time_method(methods[i].method, refit, scenes);
    printf("%s\n\n", title);
    printf("| method | median wall us | median CPU us | ratio to hybrid (CPU) | paper Table 3 ratio | mean iterations | converged | workspace bytes |\n");
    printf("|---|---|---|---|---|---|---|---|\n");
    for (i = 0; i < NMETHODS; ++i) {
        char paper[32] = "-";
        if (methods[i].paper_s > 0.0) snprintf(paper, sizeof paper, "%.2f", methods[i].paper_s / 0.20);
        printf("| %s | %.0f | %.0f | %.2f | %s | %.1f | %d/%d | %zu (%.1f KiB) |\n", methods[i].name, t[i].wall * 1e6,
               t[i].cpu * 1e6, t[i].cpu / t[NMETHODS - 1].cpu, paper, t[i].iters, t[i].conv, scenes, t[i].bytes,
               t[i].bytes / 1024.0);
    }
    printf("\n");
}

int main(int argc, char **argv)
{
    int quick = argc > 1 && strcmp(argv[1], "quick") == 0, scenes = quick ? 10 : 100;
    if (argc > 2 && strcmp(argv[1], "profile") == 0) {
        int method = atoi(argv[2]), count = argc > 3 ? atoi(argv[3]) : 2000;
        timing t = time_method(method, -1, count > 0 ? count : 2000);
        printf("method %d: median CPU %.0f us, %.1f iterations\n", method, t.cpu * 1e6, t.iters);
        return 0;
    }
    printf("Median time of one subsfm_sb_solve, %d x %d, planar scenes of the Table 1 generator,\n"
           "tau 0.1-0.2, 1 px, %d scenes, one core (OPENBLAS_NUM_THREADS=1). The paper's Table 3 is\n"
           "MATLAB on a Pentium III 800 MHz (hybrid 0.20 s): only the ratios compare.\n\n", NP, NF, scenes);
    table(-1, scenes, "Library defaults (tolerance 1e-9, refit_steps 1, whitening, correction):");
    table(0, scenes, "The paper's iteration (refit_steps 0; correction and whitening on):");
    return 0;
}
