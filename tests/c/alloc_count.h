/* alloc_count.h - counts heap allocations made anywhere in the test process
 * (the library, LAPACK, OpenBLAS), so that a test can assert that a solve
 * allocates nothing. Include it in exactly one test file of a binary: it
 * defines malloc, calloc, realloc and free, which take precedence over the C
 * library's for the whole process, and forwards them to glibc's __libc_*
 * entry points. glibc only (the test suites run on Debian).
 *
 * Use:  ac_reset(); st = subsfm_..._solve(...); n = ac_count(); then assert on
 *       st and n. No Check assertion in between: Check itself allocates.
 * Do one warm-up call first: OpenBLAS may set up buffers on its first use.
 * Under AddressSanitizer (make check-asan defines SUBSFM_ASAN) leave it out:
 * ASan owns malloc. */
#ifndef SUBSFM_ALLOC_COUNT_H
#define SUBSFM_ALLOC_COUNT_H

#include <stddef.h>

extern void *__libc_malloc(size_t);
extern void *__libc_calloc(size_t, size_t);
extern void *__libc_realloc(void *, size_t);
extern void __libc_free(void *);

static volatile long ac_allocations;

void *malloc(size_t n) { ++ac_allocations; return __libc_malloc(n); }
void *calloc(size_t n, size_t s) { ++ac_allocations; return __libc_calloc(n, s); }
void *realloc(void *p, size_t n) { ++ac_allocations; return __libc_realloc(p, n); }
void free(void *p) { __libc_free(p); }

static void ac_reset(void) { ac_allocations = 0; }
static long ac_count(void) { return ac_allocations; }

#endif
