/* bench_throughput.c - windows solved per second by 1 and by 2 threads, each
 * thread solving its own independent windows with its own workspace (the
 * header's thread contract), and the scaling 2-thread / 1-thread throughput.
 * The windows: paper-000 Table 1 scenes, 20 points x 8 frames, general motion,
 * 1 px noise, method AUTO. Wall time (CLOCK_MONOTONIC), median of REPEATS runs
 * of WINDOWS solves per thread. Run with OPENBLAS_NUM_THREADS=1 (a threaded
 * OpenBLAS under concurrent callers was measured about 1000x slower per solve).
 *     build/bench/bench_throughput [windows_per_thread] [repeats]
 * On a machine shared with other jobs the scaling is a lower bound. */
#define _POSIX_C_SOURCE 200809L
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "subsfm.h"

#define NF 8
#define NP 20
#define SCENES 16

static double x[SCENES][NF * NP * 2];
static size_t ws_bytes;

typedef struct job { int windows, failures; void *ws; } job;

static void *solve_windows(void *arg)
{
    job *j = (job *)arg;
    double R[NF * 9], T[NF * 3], Z[NP];
    int k;
    for (k = 0; k < j->windows; ++k)
        if (subsfm_sb_solve(R, T, Z, NULL, x[k % SCENES], NF, NP, NULL, NULL, j->ws, ws_bytes) < 0)
            ++j->failures;
    return NULL;
}

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* Seconds for `threads` threads to solve `windows` windows each. */
static double run(int threads, int windows, job *jobs)
{
    pthread_t th[2];
    double t0 = now();
    int t;
    for (t = 0; t < threads; ++t) {
        jobs[t].windows = windows;
        pthread_create(&th[t], NULL, solve_windows, &jobs[t]);
    }
    for (t = 0; t < threads; ++t) pthread_join(th[t], NULL);
    return now() - t0;
}

static int by_value(const void *a, const void *b)
{
    double d = *(const double *)a - *(const double *)b;
    return (d > 0) - (d < 0);
}

int main(int argc, char **argv)
{
    int windows = argc > 1 ? atoi(argv[1]) : 400, repeats = argc > 2 ? atoi(argv[2]) : 9;
    double rate[3] = {0, 0, 0}, *times;
    subsfm_sb_scene_options so;
    job jobs[2];
    int k, threads;
    if (windows < 1 || repeats < 1) return 2;
    for (k = 0; k < SCENES; ++k) {
        double R[NF * 9], T[NF * 3], Z[NP];
        subsfm_sb_scene_options_init(&so);
        so.noise_px = 1.0;
        so.seed = (uint64_t)k;
        if (subsfm_sb_scene_generate(x[k], R, T, Z, NULL, NULL, &so) != SUBSFM_OK) return 1;
    }
    if (subsfm_sb_workspace_size(&ws_bytes, NF, NP, NULL) != SUBSFM_OK) return 1;
    times = (double *)malloc(sizeof(double) * (size_t)repeats);
    for (k = 0; k < 2; ++k) {
        jobs[k].ws = malloc(ws_bytes); /* malloc's alignment is enough (16) */
        jobs[k].failures = 0;
    }
    run(2, windows / 4 + 1, jobs); /* warm-up */
    for (threads = 1; threads <= 2; ++threads) {
        for (k = 0; k < repeats; ++k) times[k] = run(threads, windows, jobs);
        qsort(times, (size_t)repeats, sizeof times[0], by_value);
        rate[threads] = threads * windows / times[repeats / 2];
        printf("%d thread%s: %8.0f windows/s (median of %d runs of %d windows per thread, %.3f s)\n",
               threads, threads == 1 ? " " : "s", rate[threads], repeats, windows, times[repeats / 2]);
    }
    printf("scaling 2 threads / 1 thread: %.2fx (%d failed solves)\n", rate[2] / rate[1],
           jobs[0].failures + jobs[1].failures);
    for (k = 0; k < 2; ++k) free(jobs[k].ws);
    free(times);
    return 0;
}
