/* bench_refine.c - CPU time of the refinement in C (no Python) and how it grows with
 * the number of points: calibrated (general and planar) on paper-000 scenes from
 * subsfm_sb_scene_generate (Table 1 settings, 1 px noise), refined from the ground truth
 * (the paper's "optimal" algorithm) or from the converged small-baseline solve of the
 * same window; projective on random cameras around a point cloud (1 px). Prints
 * Markdown: the median CPU time of many solves (CLOCK_THREAD_CPUTIME_ID, one thread,
 * run with OPENBLAS_NUM_THREADS=1).
 *   bench_refine [quick]        the table
 *   bench_refine time NAME REPS the median CPU time of REPS solves of NAME
 *   bench_refine history NAME   the cost after every attempt of one solve of NAME and its
 *                               excess over the final cost, relative
 *   bench_refine one NAME       one solve of the problem NAME, its final cost to 17 digits
 *                               (for callgrind, see
 *                               bench/bench_refine_compare.sh, which builds this file
 *                               against a baseline commit's library and this one's) */
#define _POSIX_C_SOURCE 200112L
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "subsfm.h"
#include "bench_util.h"

static double cpu_now(void) { return clock_s(CLOCK_THREAD_CPUTIME_ID); }

typedef struct problem {
    const char *name;
    /* start: 0 the ground truth, 1 sb_solve's answer, 2 the refinement's own optimum
     * (sb_solve's answer refined, its points X passed back: a converged start) */
    int projective, planar, converged_start;
    int np, nf, reps;
} problem;

static const problem PROBLEMS[] = {
    { "cal20x8", 0, 0, 0, 20, 8, 200 },
    { "cal20x8conv", 0, 0, 1, 20, 8, 200 },
    { "cal20x8opt", 0, 0, 2, 20, 8, 200 },
    { "planar20x8", 0, 1, 0, 20, 8, 200 },
    { "cal100x8", 0, 0, 0, 100, 8, 50 },
    { "cal1000x8", 0, 0, 0, 1000, 8, 9 },
    { "cal10000x8", 0, 0, 0, 10000, 8, 5 },
    { "cal100000x8", 0, 0, 0, 100000, 8, 3 },
    { "cal1000x30", 0, 0, 0, 1000, 30, 3 },
    { "proj30x10", 1, 0, 0, 30, 10, 50 },
    { "proj100x10", 1, 0, 0, 100, 10, 20 },
    { "proj1000x10", 1, 0, 0, 1000, 10, 5 },
    { "proj1000x30", 1, 0, 0, 1000, 30, 3 },
};
#define N_PROBLEMS (int)(sizeof PROBLEMS / sizeof PROBLEMS[0])

typedef struct measured {
    int status, iterations, termination;
    double median_ms, rms_px, mb, final_cost;
} measured;

static double median_of(double *t, int n)
{
    qsort(t, (size_t)n, sizeof *t, cmp_double);
    return n % 2 ? t[n / 2] : 0.5 * (t[n / 2 - 1] + t[n / 2]);
}

/* The start of a calibrated problem: the ground truth, or the converged forced-motion
 * small-baseline solve (general or planar hybrid) of the same window. */
static void calibrated_start(double *R, double *T, double *Z, const double *x, const problem *p)
{
    subsfm_sb_options so;
    size_t bytes = 0;
    void *ws;
    subsfm_sb_options_init(&so);
    so.motion = p->planar ? SUBSFM_MOTION_PLANAR : SUBSFM_MOTION_GENERAL;
    subsfm_sb_workspace_size(&bytes, p->nf, p->np, &so);
    ws = aligned(bytes);
    if (subsfm_sb_solve(R, T, Z, NULL, x, p->nf, p->np, NULL, &so, ws, bytes) < 0) {
        printf("sb_solve failed\n");
        exit(1);
    }
    free(ws);
}

/* The cost after every attempt of the last solve, when not NULL ("history" mode). */
static double *g_history;

static measured calibrated(const problem *p, int reps)
{
    const int nf = p->nf, np = p->np;
    subsfm_sb_scene_options so;
    subsfm_refine_options ro;
    subsfm_refine_report rep;
    size_t ws_size = 0;
    double *x = malloc(sizeof(double) * 2 * nf * np), *R = malloc(sizeof(double) * 9 * nf),
           *T = malloc(sizeof(double) * 3 * nf), *Z = malloc(sizeof(double) * np),
           *Ro = malloc(sizeof(double) * 9 * nf), *To = malloc(sizeof(double) * 3 * nf),
           *Zo = malloc(sizeof(double) * np), *t = malloc(sizeof(double) * reps), n[3],
           *X = NULL;
    measured m;
    void *ws;
    int k;
    subsfm_sb_scene_options_init(&so);
    so.np = np;
    so.nf = nf;
    so.motion = p->planar ? SUBSFM_MOTION_PLANAR : SUBSFM_MOTION_GENERAL;
    so.noise_px = 1.0;
    so.seed = 7;
    if (subsfm_sb_scene_generate(x, R, T, Z, n, NULL, &so) != SUBSFM_OK) { printf("scene failed\n"); exit(1); }
    if (p->converged_start) calibrated_start(R, T, Z, x, p);
    subsfm_refine_options_init(&ro);
    ro.planar = p->planar;
    ro.focal_px = 250.0;
    subsfm_refine_workspace_size(&ws_size, nf, np, &ro);
    ws = aligned(ws_size);
    subsfm_refine_report_init(&rep);
    if (p->converged_start == 2) {
        /* the optimum: R, T, X of one refinement (through the _visible entry point,
         * which the instruction counts of bench_refine_compare.sh leave out) run to
         * the exact minimum: uncertainty_tolerance 0 where the library has it
         * (written by offset, so that this file also builds against the headers of
         * baseline commits without the field) */
        subsfm_refine_options exact = ro;
        const size_t at = offsetof(subsfm_refine_options, initial_damping) + sizeof(double);
        const double zero = 0.0;
        if (sizeof exact >= at + sizeof zero) memcpy((char *)&exact + at, &zero, sizeof zero);
        X = malloc(sizeof(double) * 3 * np);
        subsfm_refine_solve_visible(Ro, To, Zo, X, NULL, &rep, NULL, x, NULL, R, T, Z, NULL, NULL, nf,
                                    np, &exact, ws, ws_size);
        memcpy(R, Ro, sizeof(double) * 9 * nf);
        memcpy(T, To, sizeof(double) * 3 * nf);
    }
    for (k = 0; k < reps; ++k) {
        double t0 = cpu_now();
        m.status = subsfm_refine_solve(Ro, To, Zo, NULL, NULL, &rep, g_history, x, R, T, X ? NULL : Z, X,
                                       p->planar ? n : NULL, nf, np, &ro, ws, ws_size);
        t[k] = cpu_now() - t0;
    }
    m.median_ms = 1e3 * median_of(t, reps);
    m.iterations = rep.iterations;
    m.termination = rep.termination;
    m.rms_px = 250.0 * sqrt(rep.final_cost / (nf * np));
    m.final_cost = rep.final_cost;
    m.mb = ws_size / 1048576.0;
    free(x); free(R); free(T); free(Z); free(Ro); free(To); free(Zo); free(t); free(ws); free(X);
    return m;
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

/* P = K [R | (0, 0, 2000)], R a random rotation of angle ~0.3 rad. */
static void random_camera(double *P, unsigned long long *seed)
{
    double w[3], Rm[9], K[9] = { 1000, 0, 320, 0, 1000, 240, 0, 0, 1 }, th, c, s, kx, ky, kz, v;
    int a, b;
    for (a = 0; a < 3; ++a) w[a] = 0.3 * gauss(seed);
    th = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    c = cos(th); s = sin(th); kx = w[0] / th; ky = w[1] / th; kz = w[2] / th; v = 1 - c;
    Rm[0] = c + kx * kx * v; Rm[1] = kx * ky * v - kz * s; Rm[2] = kx * kz * v + ky * s;
    Rm[3] = ky * kx * v + kz * s; Rm[4] = c + ky * ky * v; Rm[5] = ky * kz * v - kx * s;
    Rm[6] = kz * kx * v - ky * s; Rm[7] = kz * ky * v + kx * s; Rm[8] = c + kz * kz * v;
    for (a = 0; a < 3; ++a) {
        for (b = 0; b < 3; ++b) P[4 * a + b] = K[3 * a] * Rm[b] + K[3 * a + 1] * Rm[3 + b] + K[3 * a + 2] * Rm[6 + b];
        P[4 * a + 3] = K[3 * a + 2] * 2000.0;
    }
}

static measured projective(const problem *p, int reps)
{
    const int n = p->np, m = p->nf;
    unsigned long long seed = 11;
    double *u = malloc(sizeof(double) * 2 * m * n), *P = malloc(sizeof(double) * 12 * m),
           *X = malloc(sizeof(double) * 4 * n), *Po = malloc(sizeof(double) * 12 * m),
           *Xo = malloc(sizeof(double) * 4 * n), *t = malloc(sizeof(double) * reps);
    subsfm_refine_report rep;
    size_t ws_size = 0;
    measured out;
    void *ws;
    int i, j, a, b, k;
    for (j = 0; j < n; ++j) {
        for (a = 0; a < 3; ++a) X[a * n + j] = 400.0 * uni(&seed) - 200.0;
        X[3 * n + j] = 1.0;
    }
    for (i = 0; i < m; ++i) random_camera(P + 12 * i, &seed);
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
        double t0 = cpu_now();
        out.status = subsfm_refine_projective_solve(Po, Xo, &rep, g_history, u, P, X, m, n, NULL, ws, ws_size);
        t[k] = cpu_now() - t0;
    }
    out.median_ms = 1e3 * median_of(t, reps);
    out.iterations = rep.iterations;
    out.termination = rep.termination;
    out.rms_px = sqrt(rep.final_cost / (2.0 * m * n - 3.0 * n - 11.0 * m + 15.0));
    out.final_cost = rep.final_cost;
    out.mb = ws_size / 1048576.0;
    free(u); free(P); free(X); free(Po); free(Xo); free(t); free(ws);
    return out;
}

static measured run(const problem *p, int reps)
{
    return p->projective ? projective(p, reps) : calibrated(p, reps);
}

int main(int argc, char **argv)
{
    int quick = argc > 1 && strcmp(argv[1], "quick") == 0, k;
    if (argc > 2 && strcmp(argv[1], "one") == 0) {
        for (k = 0; k < N_PROBLEMS; ++k)
            if (strcmp(argv[2], PROBLEMS[k].name) == 0) {
                measured m = run(&PROBLEMS[k], 1);
                printf("%s status %d iterations %d rms %.6f cost %.17g\n", argv[2], m.status, m.iterations, m.rms_px,
                       m.final_cost);
                return 0;
            }
        printf("unknown problem %s\n", argv[2]);
        return 1;
    }
    if (argc > 2 && strcmp(argv[1], "history") == 0) {
        static double h[1001];
        g_history = h;
        for (k = 0; k < N_PROBLEMS; ++k)
            if (strcmp(argv[2], PROBLEMS[k].name) == 0) {
                measured m = run(&PROBLEMS[k], 1);
                int it;
                printf("%s status %d iterations %d termination %d\n", argv[2], m.status, m.iterations,
                       m.termination);
                for (it = 0; it <= m.iterations && it < 1001; ++it)
                    printf("%d %.17g %.3e\n", it, h[it], (h[it] - m.final_cost) / m.final_cost);
                return 0;
            }
        printf("unknown problem %s\n", argv[2]);
        return 1;
    }
    if (argc > 3 && strcmp(argv[1], "time") == 0) {
        for (k = 0; k < N_PROBLEMS; ++k)
            if (strcmp(argv[2], PROBLEMS[k].name) == 0) {
                measured m = run(&PROBLEMS[k], atoi(argv[3]) > 0 ? atoi(argv[3]) : 1);
                printf("%s median_ms %.4f iterations %d\n", argv[2], m.median_ms, m.iterations);
                return 0;
            }
        printf("unknown problem %s\n", argv[2]);
        return 1;
    }
    printf("Refinement in C, median CPU time of repeated solves (fewer with \"quick\"), 1 px noise "
           "(calibrated: subsfm_sb_scene_generate, Table 1 settings, f = 250 px, from the ground "
           "truth or from the converged small-baseline solve; projective: points in a 400-unit box, "
           "cameras 2000 away, f = 1000 px, from the ground truth).\n\n");
    printf("| problem | points x frames | status | iterations | median ms | us / iteration | rms px (calibrated) or sigma-hat px (projective) | workspace MB |\n");
    printf("|---|---|---|---|---|---|---|---|\n");
    for (k = 0; k < N_PROBLEMS; ++k) {
        const problem *p = &PROBLEMS[k];
        int reps = quick ? (p->reps > 10 ? 10 : 1) : p->reps;
        measured m = run(p, reps);
        printf("| %s %s | %d x %d | %d | %d | %.3f | %.1f | %.3f | %.2f |\n",
               p->projective ? "projective" : p->planar ? "calibrated planar" : "calibrated general",
               p->converged_start == 2   ? "(from its own optimum)"
               : p->converged_start == 1 ? "(from the sb solve)"
                                         : "(from the GT)", p->np, p->nf, m.status,
               m.iterations, m.median_ms, 1e3 * m.median_ms / (m.iterations > 0 ? m.iterations : 1),
               m.rms_px, m.mb);
    }
    return 0;
}
