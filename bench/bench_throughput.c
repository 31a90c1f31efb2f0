/* bench_throughput.c - windows solved per second by 1 and by 2 threads, each
 * thread solving its own independent windows with its own workspace (the
 * header's thread contract), and the scaling 2-thread / 1-thread throughput.
 * The windows: paper-000 Table 1 scenes, 20 points x 8 frames, general motion,
 * 1 px noise, method AUTO. Wall time (CLOCK_MONOTONIC), median of REPEATS runs
 * of WINDOWS solves per thread. Run with OPENBLAS_NUM_THREADS=1 (a threaded
 * OpenBLAS under concurrent callers was measured about 1000x slower per solve).
 *     build/bench/bench_throughput [windows_per_thread] [repeats]
 * On a machine shared with other jobs the scaling is a lower bound: the load
 * average (getloadavg, as uptime shows it) is printed before and after the
 * runs, to be quoted beside the figures (docs/port.md, Threads). */
#define _DEFAULT_SOURCE /* getloadavg */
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

typedef struct job { int windows, failures; void *ws; double cpu; } job;

static double clock_seconds(clockid_t id)
{
    struct timespec t;
    clock_gettime(id, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static void *solve_windows(void *arg)
{
    job *j = (job *)arg;
    double R[NF * 9], T[NF * 3], Z[NP];
    int k;
    double c0 = clock_seconds(CLOCK_THREAD_CPUTIME_ID);
    for (k = 0; k < j->windows; ++k)
        if (subsfm_sb_solve(R, T, Z, NULL, x[k % SCENES], NF, NP, NULL, NULL, j->ws, ws_bytes) < 0)
            ++j->failures;
    j->cpu = clock_seconds(CLOCK_THREAD_CPUTIME_ID) - c0;
    return NULL;
}

static double now(void) { return clock_seconds(CLOCK_MONOTONIC); }

/* Seconds for `threads` threads to solve `windows` windows each; *cpu: the
 * threads' CPU seconds per window. */
static double run(int threads, int windows, job *jobs, double *cpu)
{
    pthread_t th[2];
    double t0 = now();
    int t;
    for (t = 0; t < threads; ++t) {
        jobs[t].windows = windows;
        pthread_create(&th[t], NULL, solve_windows, &jobs[t]);
    }
    for (t = 0; t < threads; ++t) pthread_join(th[t], NULL);
    *cpu = 0.0;
    for (t = 0; t < threads; ++t) *cpu += jobs[t].cpu / (threads * windows);
    return now() - t0;
}

/* The 1, 5 and 15 minute load averages, as uptime prints them. */
static void print_load(const char *when)
{
    double load[3];
    if (getloadavg(load, 3) == 3) printf("load average %s: %.2f, %.2f, %.2f\n", when, load[0], load[1], load[2]);
}

static int by_value(const void *a, const void *b)
{
    double d = *(const double *)a - *(const double *)b;
    return (d > 0) - (d < 0);
}

int main(int argc, char **argv)
{
    int windows = argc > 1 ? atoi(argv[1]) : 400, repeats = argc > 2 ? atoi(argv[2]) : 9;
    double rate[3] = {0, 0, 0}, cpu_ms[3] = {0, 0, 0}, *times, *cpus;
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
    cpus = (double *)malloc(sizeof(double) * (size_t)repeats);
    if (times == NULL || cpus == NULL) return 1;
    for (k = 0; k < 2; ++k) {
        jobs[k].ws = malloc(ws_bytes); /* malloc's alignment is enough (16) */
        jobs[k].failures = 0;
    }
    print_load("before");
    run(2, windows / 4 + 1, jobs, &cpus[0]); /* warm-up */
    for (threads = 1; threads <= 2; ++threads) {
        for (k = 0; k < repeats; ++k) times[k] = run(threads, windows, jobs, &cpus[k]);
        qsort(times, (size_t)repeats, sizeof times[0], by_value);
        qsort(cpus, (size_t)repeats, sizeof cpus[0], by_value);
        rate[threads] = threads * windows / times[repeats / 2];
        cpu_ms[threads] = 1e3 * cpus[repeats / 2];
        /* cores the run was given: CPU seconds per wall second (the machine's
         * share, e.g. a scheduler group's, bounds the wall scaling) */
        printf("%d thread%s: %8.1f windows/s wall, %.3f ms CPU per window, %.2f cores used (medians of %d "
               "runs of %d windows per thread, %.3f s)\n", threads, threads == 1 ? " " : "s", rate[threads],
               cpu_ms[threads], rate[threads] * cpu_ms[threads] / 1e3, repeats, windows, times[repeats / 2]);
    }
    /* the CPU time per window is what the library controls: equal with 1 and
     * 2 threads means no shared state slows the solves; the wall scaling adds
     * whatever share of the cores the machine gives */
    printf("scaling 2 threads / 1 thread: %.2fx wall throughput, %.2fx CPU time per window (%d failed solves)\n",
           rate[2] / rate[1], cpu_ms[2] / cpu_ms[1], jobs[0].failures + jobs[1].failures);
    print_load("after");
    for (k = 0; k < 2; ++k) free(jobs[k].ws);
    free(times);
    free(cpus);
    return 0;
}
