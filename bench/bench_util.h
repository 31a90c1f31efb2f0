/* bench_util.h - what the C benchmarks share: clocks, a comparator for
 * medians, and aligned buffers. Header-only; include after defining
 * _POSIX_C_SOURCE (clock_gettime, posix_memalign). Bench code only: the
 * library itself never allocates. */
#ifndef SUBSFM_BENCH_UTIL_H
#define SUBSFM_BENCH_UTIL_H

#include <stdlib.h>
#include <time.h>

/* Seconds on clock `id` (CLOCK_MONOTONIC for wall time,
 * CLOCK_THREAD_CPUTIME_ID for the thread's CPU time). */
static inline double clock_s(clockid_t id)
{
    struct timespec t;
    clock_gettime(id, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

/* qsort comparator of doubles, ascending (for medians). */
static inline int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

/* n bytes aligned to 64 (above SUBSFM_WORKSPACE_ALIGNMENT); free() them. */
static inline void *aligned(size_t n)
{
    void *p = NULL;
    if (posix_memalign(&p, 64, n ? n : 1) != 0) return NULL;
    return p;
}

#endif
