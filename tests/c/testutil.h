/* testutil.h - helpers shared by the Check suites: aligned test buffers, a
 * runner main, and numerical comparisons. Header-only (one suite per binary). */
#ifndef SUBSFM_TESTUTIL_H
#define SUBSFM_TESTUTIL_H

#include <check.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "subsfm.h"

/* A heap buffer of `size` bytes at an address aligned to `align` plus
 * `offset` bytes, so tests can hand out exactly-sized or misaligned
 * workspaces. Free with tu_free(). */
typedef struct tu_buffer { void *raw; void *ptr; size_t size; } tu_buffer;

static tu_buffer tu_alloc(size_t size, size_t offset)
{
    tu_buffer b;
    unsigned char *raw = (unsigned char *)malloc(size + 64 + offset);
    uintptr_t p = ((uintptr_t)raw + 63u) & ~(uintptr_t)63u;
    b.raw = raw;
    b.ptr = (void *)(p + offset);
    b.size = size;
    return b;
}

static void tu_free(tu_buffer *b) { free(b->raw); b->raw = b->ptr = NULL; }

/* Run one suite and return the process exit status. */
static int tu_run_suite(Suite *s)
{
    SRunner *sr = srunner_create(s);
    int failed;
    srunner_run_all(sr, CK_NORMAL);
    failed = srunner_ntests_failed(sr);
    srunner_free(sr);
    return failed == 0 ? EXIT_SUCCESS : EXIT_FAILURE;
}

/* The status of a size query whose byte count needs more than 32 bits: OK
 * where size_t has 64 bits, SUBSFM_ERR_SIZE_OVERFLOW on a 32-bit target
 * (make check-targets runs the suites on i386 and armhf). */
#define TU_OK_IF_64BIT ((uint64_t)SIZE_MAX > 0xFFFFFFFFu ? SUBSFM_OK : SUBSFM_ERR_SIZE_OVERFLOW)

static double tu_max_abs_diff(const double *a, const double *b, size_t n)
{
    double m = 0.0;
    size_t i;
    for (i = 0; i < n; ++i) {
        double d = fabs(a[i] - b[i]);
        if (!(d <= m)) m = d; /* NaN propagates as NaN > anything fails: keep it */
    }
    return m;
}

#endif
