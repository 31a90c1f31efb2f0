/* bench_projective_speed.c - speed and output difference of the projective
 * batch solver and the stream, for two or more builds of the library in the
 * same process (issue 12; issue 10 for the difference).
 *
 *   bench_projective_speed [time] [-r RUNS] LIB [LIB ...]
 *       median thread CPU time per solve, its range, iterations and sigma-hat;
 *       the runs interleaved (LIB 1, LIB 2, ..., LIB 1, ...) so that machine
 *       load hits every build alike. Cases: section 5.1 scenes of n = 5000,
 *       m = 36 and n = 15, m = 20 at sigma = 1 px, seed 1 (batch), and the
 *       stream (window 10) over the same scenes;
 *   bench_projective_speed count LIB [LIB ...]
 *       the same cases once each (n = 15: 20 solves) under
 *       `valgrind --tool=callgrind --collect-atstart=no`: only the solves are
 *       collected, one dump "LIB|CASE|SOLVES" per case and library
 *       (bench/bench_projective_speed.sh prints the instructions per solve);
 *   bench_projective_speed compare [-t TRIALS] NEW BASE
 *       how much NEW's outputs differ from BASE's: the cases above and the
 *       paper's set-ups (sections 5.1 and 5.2, n = 15, m = 10 and 20, sigma =
 *       0 ... 5 px, TRIALS seeds per cell, default 50) through the batch
 *       solver (default options) and the stream (window 10, one step per
 *       frame): solves with identical bits (status, iterations, sigma-hat,
 *       depths), the largest relative sigma-hat difference and depth
 *       difference (relative to the rms depth), changed iteration counts and
 *       statuses, the mean sigma-hat of both.
 * Each LIB is a path to a libsubsfm shared library; scenes come from the
 * first library's generator. Run with OPENBLAS_NUM_THREADS=1. */
#define _POSIX_C_SOURCE 200809L
#include <subsfm.h>
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <valgrind/callgrind.h>
#include "bench_util.h"

typedef struct api {
    const char *path;
    void (*options_init)(subsfm_proj_options *);
    subsfm_status (*workspace_size)(size_t *, int, int, const subsfm_proj_options *);
    subsfm_status (*solve)(double *, double *, double *, double *, subsfm_proj_info *, const double *, int,
                           int, const subsfm_proj_options *, void *, size_t);
    subsfm_status (*state_size)(size_t *, int, int);
    subsfm_status (*stream_init)(void *, size_t, int, int, const subsfm_proj_stream_options *);
    subsfm_status (*add_frame)(void *, const double *, int);
    subsfm_status (*result)(double *, double *, double *, subsfm_proj_info *, const void *);
    void (*scene_init)(subsfm_proj_scene_options *);
    subsfm_status (*scene)(double *, double *, double *, const subsfm_proj_scene_options *);
} api;

static int load(api *a, const char *path)
{
    void *h = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (h == NULL) { fprintf(stderr, "%s\n", dlerror()); return 0; }
    a->path = path;
    *(void **)&a->options_init = dlsym(h, "subsfm_proj_options_init");
    *(void **)&a->workspace_size = dlsym(h, "subsfm_proj_workspace_size");
    *(void **)&a->solve = dlsym(h, "subsfm_proj_solve");
    *(void **)&a->state_size = dlsym(h, "subsfm_proj_stream_state_size");
    *(void **)&a->stream_init = dlsym(h, "subsfm_proj_stream_init");
    *(void **)&a->add_frame = dlsym(h, "subsfm_proj_stream_add_frame");
    *(void **)&a->result = dlsym(h, "subsfm_proj_stream_result");
    *(void **)&a->scene_init = dlsym(h, "subsfm_proj_scene_options_init");
    *(void **)&a->scene = dlsym(h, "subsfm_proj_scene_generate");
    return a->options_init && a->workspace_size && a->solve && a->state_size && a->stream_init &&
           a->add_frame && a->result && a->scene_init && a->scene;
}

/* One solve: status, CPU time, iterations (frames for the stream), sigma-hat
 * and (when `depths` is given) the depths. */
typedef struct result { double t, sigma_hat; int iterations, status; } result;

static result run_batch(const api *a, const double *u, int m, int n, double *depths, int counting)
{
    result r = { 0.0, 0.0, 0, 0 };
    subsfm_proj_options o;
    subsfm_proj_info info;
    size_t bytes = 0;
    void *ws;
    double t0;
    a->options_init(&o);
    a->workspace_size(&bytes, m, n, &o);
    ws = aligned(bytes);
    memset(&info, 0, sizeof info);
    info.struct_size = sizeof info;
    if (counting) CALLGRIND_TOGGLE_COLLECT;
    t0 = clock_s(CLOCK_THREAD_CPUTIME_ID);
    r.status = a->solve(NULL, NULL, depths, NULL, &info, u, m, n, &o, ws, bytes);
    r.t = clock_s(CLOCK_THREAD_CPUTIME_ID) - t0;
    if (counting) CALLGRIND_TOGGLE_COLLECT;
    r.sigma_hat = info.sigma_hat;
    r.iterations = info.iterations;
    free(ws);
    return r;
}

static result run_stream(const api *a, const double *u, int m, int n, double *depths, int counting)
{
    result r = { 0.0, 0.0, 0, 0 };
    subsfm_proj_info info;
    size_t bytes = 0;
    void *state;
    double t0;
    int i;
    a->state_size(&bytes, n, m);
    state = aligned(bytes);
    memset(&info, 0, sizeof info);
    info.struct_size = sizeof info;
    if (counting) CALLGRIND_TOGGLE_COLLECT;
    t0 = clock_s(CLOCK_THREAD_CPUTIME_ID);
    r.status = a->stream_init(state, bytes, n, m, NULL);
    for (i = 0; i < m && r.status >= 0; ++i) r.status = a->add_frame(state, u + (size_t)i * n * 2, n);
    if (r.status >= 0) r.status = a->result(NULL, NULL, depths, &info, state);
    r.t = clock_s(CLOCK_THREAD_CPUTIME_ID) - t0;
    if (counting) CALLGRIND_TOGGLE_COLLECT;
    r.sigma_hat = info.sigma_hat;
    r.iterations = m;
    free(state);
    return r;
}

static result run(const api *a, const double *u, int m, int n, int stream, double *depths, int counting)
{
    return stream ? run_stream(a, u, m, n, depths, counting) : run_batch(a, u, m, n, depths, counting);
}

/* u[m][n][2] of a scene drawn by a's generator (malloc'ed), NULL on failure. */
static double *draw_scene(const api *a, int n, int m, int slowly_varying, double sigma, unsigned seed)
{
    subsfm_proj_scene_options so;
    double *u = malloc(sizeof(double) * (size_t)n * m * 2);
    a->scene_init(&so);
    so.n = n;
    so.m = m;
    so.slowly_varying = slowly_varying;
    so.noise_px = sigma;
    so.seed = seed;
    if (u != NULL && a->scene(u, NULL, NULL, &so) == SUBSFM_OK) return u;
    free(u);
    return NULL;
}

typedef struct scene_case { const char *name; int n, m, stream, runs; } scene_case;
static scene_case cases[4] = { { "batch n=5000 m=36", 5000, 36, 0, 1 }, { "batch n=15 m=20", 15, 20, 0, 20 },
                               { "stream n=5000 m=36", 5000, 36, 1, 1 }, { "stream n=15 m=20", 15, 20, 1, 20 } };

/* ---- time and count ---------------------------------------------------------- */

static int time_cases(api *libs, int nlib, int runs)
{
    int c, k, r;
    printf("| case | library | median CPU (ms) | min-max (ms) | iterations | sigma-hat (px) | status |\n");
    printf("|---|---|---|---|---|---|---|\n");
    for (c = 0; c < 4; ++c) {
        const int total = runs * cases[c].runs;
        double *u = draw_scene(&libs[0], cases[c].n, cases[c].m, 0, 1.0, 1), *times[8];
        result last[8];
        if (u == NULL) return 1;
        for (k = 0; k < nlib; ++k) times[k] = malloc(sizeof(double) * (size_t)total);
        for (r = 0; r < total; ++r)
            for (k = 0; k < nlib; ++k) {
                last[k] = run(&libs[k], u, cases[c].m, cases[c].n, cases[c].stream, NULL, 0);
                times[k][r] = last[k].t;
            }
        for (k = 0; k < nlib; ++k) {
            qsort(times[k], (size_t)total, sizeof(double), cmp_double);
            printf("| %s | %s | %.3f | %.3f-%.3f | %d | %.4f | %d |\n", cases[c].name, libs[k].path,
                   1e3 * times[k][total / 2], 1e3 * times[k][0], 1e3 * times[k][total - 1], last[k].iterations,
                   last[k].sigma_hat, last[k].status);
            free(times[k]);
        }
        fflush(stdout);
        free(u);
    }
    return 0;
}

static int count_cases(api *libs, int nlib)
{
    int c, k, r;
    for (c = 0; c < 4; ++c) {
        double *u = draw_scene(&libs[0], cases[c].n, cases[c].m, 0, 1.0, 1);
        if (u == NULL) return 1;
        for (k = 0; k < nlib; ++k) {
            char name[512];
            result last = { 0.0, 0.0, 0, 0 };
            for (r = 0; r < cases[c].runs; ++r) last = run(&libs[k], u, cases[c].m, cases[c].n, cases[c].stream, NULL, 1);
            snprintf(name, sizeof name, "%s|%s|%d", libs[k].path, cases[c].name, cases[c].runs);
            CALLGRIND_DUMP_STATS_AT(name);
            printf("%s\t%s\t%d\t%d\t%.6f\n", libs[k].path, cases[c].name, cases[c].runs, last.iterations,
                   last.sigma_hat);
        }
        free(u);
    }
    return 0;
}

/* ---- compare ------------------------------------------------------------------ */

typedef struct cell_stats {
    int solves, identical, changed_iterations, changed_status;
    double max_sigma_rel, max_depth_rel, sum_new, sum_base;
} cell_stats;

static void compare_answers(cell_stats *c, const result *x, const double *dx, const result *y, const double *dy,
                            size_t mn)
{
    size_t k;
    double ss = 0.0, dmax = 0.0, ds;
    int same = x->status == y->status && x->iterations == y->iterations &&
               memcmp(&x->sigma_hat, &y->sigma_hat, sizeof(double)) == 0 && memcmp(dx, dy, sizeof(double) * mn) == 0;
    ++c->solves;
    c->identical += same;
    c->changed_status += x->status != y->status;
    c->changed_iterations += x->iterations != y->iterations;
    for (k = 0; k < mn; ++k) {
        ss += dy[k] * dy[k];
        if (fabs(dx[k] - dy[k]) > dmax) dmax = fabs(dx[k] - dy[k]);
    }
    if (ss > 0.0) dmax /= sqrt(ss / (double)mn);
    if (dmax > c->max_depth_rel) c->max_depth_rel = dmax;
    ds = y->sigma_hat > 0.0 ? fabs(x->sigma_hat - y->sigma_hat) / y->sigma_hat : fabs(x->sigma_hat);
    if (ds > c->max_sigma_rel) c->max_sigma_rel = ds;
    c->sum_new += x->sigma_hat;
    c->sum_base += y->sigma_hat;
}

static void compare_cell(const api *libs, const char *name, int n, int m, int sv, double sigma, int trials,
                         int stream, unsigned seed0)
{
    cell_stats c;
    const size_t mn = (size_t)m * n;
    double *dx = calloc(mn, sizeof(double)), *dy = calloc(mn, sizeof(double));
    int t;
    memset(&c, 0, sizeof c);
    for (t = 0; t < trials; ++t) {
        double *u = draw_scene(&libs[0], n, m, sv, sigma, seed0 + (unsigned)t);
        result x, y;
        if (u == NULL) continue;
        memset(dx, 0, sizeof(double) * mn);
        memset(dy, 0, sizeof(double) * mn);
        x = run(&libs[0], u, m, n, stream, dx, 0);
        y = run(&libs[1], u, m, n, stream, dy, 0);
        compare_answers(&c, &x, dx, &y, dy, mn);
        free(u);
    }
    free(dx);
    free(dy);
    if (c.solves == 0) return;
    printf("| %s | %d | %d | %.2g | %.2g | %d | %d | %.6g | %.6g |\n", name, c.solves, c.identical, c.max_sigma_rel,
           c.max_depth_rel, c.changed_iterations, c.changed_status, c.sum_new / c.solves, c.sum_base / c.solves);
    fflush(stdout);
}

static int compare_libs(const api *libs, int trials)
{
    static const double sigmas[] = { 0.0, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0 };
    char name[128];
    int c, sv, mi, s, stream;
    printf("| cell | solves | identical bits | max rel. sigma-hat diff | max depth diff (rel. rms) | "
           "iterations changed | status changed | mean sigma-hat new | base |\n");
    printf("|---|---|---|---|---|---|---|---|---|\n");
    for (c = 0; c < 4; ++c) {
        snprintf(name, sizeof name, "%s 1px seed 1", cases[c].name);
        compare_cell(libs, name, cases[c].n, cases[c].m, 0, 1.0, 1, cases[c].stream, 1);
    }
    for (stream = 0; stream < 2; ++stream)
        for (sv = 0; sv < 2; ++sv)
            for (mi = 0; mi < 2; ++mi)
                for (s = 0; s < (int)(sizeof sigmas / sizeof sigmas[0]); ++s) {
                    const int m = mi ? 20 : 10;
                    snprintf(name, sizeof name, "%s table %d m=%d sigma=%g", stream ? "stream" : "batch", sv + 1,
                             m, sigmas[s]);
                    compare_cell(libs, name, 15, m, sv, sigmas[s], trials, stream, 1000u * (unsigned)(s + 1));
                }
    return 0;
}

int main(int argc, char **argv)
{
    api libs[8];
    int nlib = 0, runs = 9, trials = 50, k = 1;
    const char *mode = "time";
    if (argc > 1 && (strcmp(argv[1], "time") == 0 || strcmp(argv[1], "count") == 0 || strcmp(argv[1], "compare") == 0))
        mode = argv[k++];
    for (; k < argc; ++k) {
        if (strcmp(argv[k], "-r") == 0 && k + 1 < argc) { runs = atoi(argv[++k]); continue; }
        if (strcmp(argv[k], "-t") == 0 && k + 1 < argc) { trials = atoi(argv[++k]); continue; }
        if (nlib < 8 && load(&libs[nlib], argv[k])) ++nlib;
        else return 2;
    }
    if (nlib == 0 || (strcmp(mode, "compare") == 0 && nlib != 2)) {
        fprintf(stderr, "usage: %s [time|count] [-r RUNS] LIB [LIB ...] | compare [-t TRIALS] NEW BASE\n", argv[0]);
        return 2;
    }
    if (strcmp(mode, "count") == 0) return count_cases(libs, nlib);
    if (strcmp(mode, "compare") == 0) return compare_libs(libs, trials);
    return time_cases(libs, nlib, runs);
}
