/*
 * threads_probe.c - what a threaded BLAS costs concurrent callers: T threads
 * each run N solves of one kind (each thread its own workspace); prints the
 * wall time per solve and the malloc-family calls made inside the solves
 * (an interposer around glibc's allocator, counting only between the calls'
 * start and end). Run it under OPENBLAS_NUM_THREADS=1 and unset (OpenBLAS's
 * default: one thread per core) to see what pinning buys:
 *
 *   threads_probe KIND THREADS SOLVES     KIND: sb | proj | refine | refine_projective
 *
 * A measurement tool for docs/determinism.md (glibc only), not a test.
 */
#define _GNU_SOURCE
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "subsfm.h"

extern void *__libc_malloc(size_t);
extern void *__libc_calloc(size_t, size_t);
extern void *__libc_realloc(void *, size_t);
static volatile int counting;
static unsigned long allocations; /* approximate under contention: a probe */

void *malloc(size_t n) { if (counting) __atomic_fetch_add(&allocations, 1, __ATOMIC_RELAXED); return __libc_malloc(n); }
void *calloc(size_t a, size_t b) { if (counting) __atomic_fetch_add(&allocations, 1, __ATOMIC_RELAXED); return __libc_calloc(a, b); }
void *realloc(void *p, size_t n) { if (counting) __atomic_fetch_add(&allocations, 1, __ATOMIC_RELAXED); return __libc_realloc(p, n); }

typedef struct job { const char *kind; int solves; int failures; } job;

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

static void *run(void *arg)
{
    job *j = arg;
    int k;
    if (strcmp(j->kind, "sb") == 0 || strcmp(j->kind, "refine") == 0) {
        enum { NF = 8, NP = 20 };
        double x[NF * NP * 2], Rt[NF * 9], Tt[NF * 3], Zt[NP], R[NF * 9], T[NF * 3], Z[NP];
        subsfm_sb_scene_options so;
        subsfm_refine_options ro;
        size_t bytes;
        void *ws;
        subsfm_sb_scene_options_init(&so);
        so.noise_px = 0.5;
        subsfm_sb_scene_generate(x, Rt, Tt, Zt, NULL, NULL, &so);
        subsfm_refine_options_init(&ro);
        ro.focal_px = 250;
        if (j->kind[0] == 's') subsfm_sb_workspace_size(&bytes, NF, NP, NULL);
        else subsfm_refine_workspace_size(&bytes, NF, NP, &ro);
        ws = malloc(bytes);
        for (k = 0; k < j->solves; ++k) {
            int st = j->kind[0] == 's' ? subsfm_sb_solve(R, T, Z, NULL, x, NF, NP, NULL, NULL, ws, bytes)
                                       : subsfm_refine_solve(R, T, Z, NULL, NULL, NULL, NULL, x, Rt, Tt, Zt, NULL,
                                                             NULL, NF, NP, &ro, ws, bytes);
            j->failures += st < 0;
        }
        free(ws);
    } else {
        enum { M = 12, N = 100 };
        static const int unused = 0;
        double u[M * N * 2], Pt[M * 12], Xt[4 * N], P[M * 12], X[4 * N];
        subsfm_proj_scene_options so;
        size_t bytes;
        void *ws;
        (void)unused;
        subsfm_proj_scene_options_init(&so);
        so.m = M; so.n = N; so.noise_px = 1.0;
        subsfm_proj_scene_generate(u, Pt, Xt, &so);
        if (j->kind[0] == 'p') subsfm_proj_workspace_size(&bytes, M, N, NULL);
        else subsfm_refine_projective_workspace_size(&bytes, M, N, NULL);
        ws = malloc(bytes);
        for (k = 0; k < j->solves; ++k) {
            subsfm_proj_info info = { sizeof info, 0, 0, 0, 0, 0, 0, 0, 0 };
            int st = j->kind[0] == 'p' ? subsfm_proj_solve(P, X, NULL, NULL, &info, u, M, N, NULL, ws, bytes)
                                       : subsfm_refine_projective_solve(P, X, NULL, NULL, u, Pt, Xt, M, N, NULL, ws,
                                                                        bytes);
            j->failures += st < 0;
        }
        free(ws);
    }
    return NULL;
}

int main(int argc, char **argv)
{
    pthread_t th[64];
    job jobs[64];
    int t, nt, failures = 0;
    double t0, t1;
    if (argc != 4 || (nt = atoi(argv[2])) < 1 || nt > 64) {
        fprintf(stderr, "usage: threads_probe sb|proj|refine|refine_projective THREADS SOLVES\n");
        return 2;
    }
    jobs[0].kind = argv[1]; jobs[0].solves = 1; jobs[0].failures = 0;
    run(&jobs[0]); /* warm-up: OpenBLAS's buffers, the loader */
    counting = 1;
    t0 = now();
    for (t = 0; t < nt; ++t) {
        jobs[t].kind = argv[1]; jobs[t].solves = atoi(argv[3]); jobs[t].failures = 0;
        pthread_create(&th[t], NULL, run, &jobs[t]);
    }
    for (t = 0; t < nt; ++t) { pthread_join(th[t], NULL); failures += jobs[t].failures; }
    t1 = now();
    counting = 0;
    /* each thread's own workspace and scene arrays: 1 malloc (+ the stack) per thread */
    printf("%s: %d threads x %s solves: %.3f ms per solve (wall), %lu allocations in all (%d per thread are the "
           "probe's workspaces), %d failed\n", argv[1], nt, argv[3], 1e3 * (t1 - t0) / (nt * atof(argv[3])),
           allocations, 1, failures);
    return 0;
}
