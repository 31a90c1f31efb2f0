/* bench_projective_speed.c - C timing of the projective batch solver and the
 * stream, for one or more builds of the library in the same run (issue 12).
 *
 *   bench_projective_speed [-r RUNS] LIB [LIB ...]
 *
 * Each LIB is a path to a libsubsfm shared library (for example this build's
 * build/libsubsfm.so.0 and a baseline built from an older commit); the runs
 * are interleaved (LIB 1, LIB 2, ..., LIB 1, ...) so that machine load hits
 * every build alike. Prints, per case and library, the median thread CPU time,
 * its range, iterations and sigma-hat; cases: section 5.1 scenes of
 * n = 5000, m = 36 and n = 15, m = 20 at sigma = 1 px (batch), and the stream
 * (window 10) over the same scenes. Run with OPENBLAS_NUM_THREADS=1. */
#define _POSIX_C_SOURCE 200809L
#include <subsfm.h>
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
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
    return a->options_init && a->workspace_size && a->solve && a->state_size && a->stream_init &&
           a->add_frame && a->result;
}

typedef struct result { double t, sigma_hat; int iterations, status; } result;

static result run_batch(const api *a, const double *u, int m, int n)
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
    t0 = clock_s(CLOCK_THREAD_CPUTIME_ID);
    r.status = a->solve(NULL, NULL, NULL, NULL, &info, u, m, n, &o, ws, bytes);
    r.t = clock_s(CLOCK_THREAD_CPUTIME_ID) - t0;
    r.sigma_hat = info.sigma_hat;
    r.iterations = info.iterations;
    free(ws);
    return r;
}

static result run_stream(const api *a, const double *u, int m, int n)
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
    t0 = clock_s(CLOCK_THREAD_CPUTIME_ID);
    r.status = a->stream_init(state, bytes, n, m, NULL);
    for (i = 0; i < m && r.status >= 0; ++i) r.status = a->add_frame(state, u + (size_t)i * n * 2, n);
    if (r.status >= 0) r.status = a->result(NULL, NULL, NULL, &info, state);
    r.t = clock_s(CLOCK_THREAD_CPUTIME_ID) - t0;
    r.sigma_hat = info.sigma_hat;
    r.iterations = m;
    free(state);
    return r;
}

typedef struct scene_case { const char *name; int n, m, stream, runs; } scene_case;

int main(int argc, char **argv)
{
    api libs[8];
    int nlib = 0, runs = 9, c, k, r;
    scene_case cases[4] = { { "batch n=5000 m=36", 5000, 36, 0, 0 }, { "batch n=15 m=20", 15, 20, 0, 0 },
                            { "stream n=5000 m=36", 5000, 36, 1, 0 }, { "stream n=15 m=20", 15, 20, 1, 0 } };
    for (k = 1; k < argc; ++k) {
        if (strcmp(argv[k], "-r") == 0 && k + 1 < argc) { runs = atoi(argv[++k]); continue; }
        if (nlib < 8 && load(&libs[nlib], argv[k])) ++nlib;
        else return 2;
    }
    if (nlib == 0) { fprintf(stderr, "usage: %s [-r RUNS] LIB [LIB ...]\n", argv[0]); return 2; }
    cases[0].runs = cases[2].runs = runs;
    cases[1].runs = cases[3].runs = runs * 20;
    printf("| case | library | median CPU (ms) | min-max (ms) | iterations | sigma-hat (px) | status |\n");
    printf("|---|---|---|---|---|---|---|\n");
    for (c = 0; c < 4; ++c) {
        subsfm_proj_scene_options so;
        double *u, *times[8];
        result last[8];
        subsfm_proj_scene_options_init(&so);
        so.n = cases[c].n;
        so.m = cases[c].m;
        so.noise_px = 1.0;
        so.seed = 1;
        u = malloc(sizeof(double) * (size_t)so.n * so.m * 2);
        if (u == NULL || subsfm_proj_scene_generate(u, NULL, NULL, &so) != SUBSFM_OK) return 1;
        for (k = 0; k < nlib; ++k) times[k] = malloc(sizeof(double) * (size_t)cases[c].runs);
        for (r = 0; r < cases[c].runs; ++r)
            for (k = 0; k < nlib; ++k) {
                last[k] = cases[c].stream ? run_stream(&libs[k], u, so.m, so.n) : run_batch(&libs[k], u, so.m, so.n);
                times[k][r] = last[k].t;
            }
        for (k = 0; k < nlib; ++k) {
            qsort(times[k], (size_t)cases[c].runs, sizeof(double), cmp_double);
            printf("| %s | %s | %.3f | %.3f-%.3f | %d | %.4f | %d |\n", cases[c].name, libs[k].path,
                   1e3 * times[k][cases[c].runs / 2], 1e3 * times[k][0], 1e3 * times[k][cases[c].runs - 1],
                   last[k].iterations, last[k].sigma_hat, last[k].status);
            free(times[k]);
        }
        fflush(stdout);
        free(u);
    }
    return 0;
}
