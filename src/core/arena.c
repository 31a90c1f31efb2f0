/* arena.c - aligned slices of a caller-owned buffer, and size arithmetic. */
#include "core.h"
#include <math.h>
#include <string.h>
#if defined(__SANITIZE_ADDRESS__)
#include <sanitizer/asan_interface.h>
#define SF_POISON(p, n) ASAN_POISON_MEMORY_REGION((p), (n))
#define SF_UNPOISON(p, n) ASAN_UNPOISON_MEMORY_REGION((p), (n))
#else
#define SF_POISON(p, n) ((void)(p), (void)(n))
#define SF_UNPOISON(p, n) ((void)(p), (void)(n))
#endif

size_t sf_size_mul(size_t a, size_t b, int *overflow)
{
    if (a != 0 && b > SIZE_MAX / a) { *overflow = 1; return 0; }
    return a * b;
}

size_t sf_size_add(size_t a, size_t b, int *overflow)
{
    if (b > SIZE_MAX - a) { *overflow = 1; return 0; }
    return a + b;
}

size_t sf_size_mul3(size_t a, size_t b, size_t c, int *overflow)
{
    return sf_size_mul(sf_size_mul(a, b, overflow), c, overflow);
}

void sf_arena_measure(sf_arena *a)
{
    sf_arena_init(a, NULL, SIZE_MAX);
}

void sf_arena_init(sf_arena *a, void *base, size_t capacity)
{
    a->base = (unsigned char *)base;
    a->capacity = capacity;
    a->used = 0;
    a->overflow = 0;
    a->exhausted = 0;
    a->guarded = 0;
}

void sf_arena_init_guarded(sf_arena *a, void *base, size_t capacity)
{
    sf_arena_init(a, base, capacity);
    if (base == NULL) return;
    a->guarded = 1;
    SF_POISON(base, capacity);
}

void sf_arena_release(sf_arena *a)
{
    if (a->guarded && a->base != NULL) SF_UNPOISON(a->base, a->capacity);
    a->guarded = 0;
}

void sf_arena_sub(sf_arena *a, double *region, size_t doubles)
{
    if (region == NULL) sf_arena_measure(a);
    else sf_arena_init(a, region, doubles * sizeof(double));
}

static size_t round_up_to_alignment(size_t n, int *overflow)
{
    const size_t mask = (size_t)SUBSFM_WORKSPACE_ALIGNMENT - 1;
    return sf_size_add(n, mask, overflow) & ~mask;
}

void *sf_arena_bytes(sf_arena *a, size_t count, size_t elem_size)
{
    size_t want = sf_size_mul(count, elem_size, &a->overflow);
    size_t bytes = round_up_to_alignment(want, &a->overflow);
    size_t start = a->used;
    size_t end = sf_size_add(sf_size_add(start, bytes, &a->overflow), SF_ARENA_REDZONE, &a->overflow);
    if (a->overflow) return NULL;
    if (end > a->capacity) { a->exhausted = 1; return NULL; }
    a->used = end;
    if (a->base == NULL || count == 0) return NULL;
    if (a->guarded) SF_UNPOISON(a->base + start, want); /* the pad and the redzone stay poisoned */
    return a->base + start;
}

double *sf_arena_doubles(sf_arena *a, size_t count)
{
    return (double *)sf_arena_bytes(a, count, sizeof(double));
}

int *sf_arena_ints(sf_arena *a, size_t count)
{
    return (int *)sf_arena_bytes(a, count, sizeof(int));
}

size_t sf_arena_total(const sf_arena *a)
{
    if (a->overflow) return SIZE_MAX;
    /* Never report 0: a zero-byte buffer would make every caller special-case it. */
    return a->used == 0 ? SUBSFM_WORKSPACE_ALIGNMENT : a->used;
}

subsfm_status sf_workspace_check(const void *buf, size_t size, size_t needed)
{
    if (needed == SIZE_MAX) return SUBSFM_ERR_SIZE_OVERFLOW;
    if (buf == NULL) return SUBSFM_ERR_NULL_POINTER;
    if (((uintptr_t)buf % SUBSFM_WORKSPACE_ALIGNMENT) != 0) return SUBSFM_ERR_WORKSPACE_MISALIGNED;
    if (size < needed) return SUBSFM_ERR_WORKSPACE_TOO_SMALL;
    return SUBSFM_OK;
}

int sf_all_finite(const double *v, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i)
        if (!isfinite(v[i])) return 0;
    return 1;
}

int sf_all_positive_finite(const double *v, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i)
        if (!(v[i] > 0.0) || !isfinite(v[i])) return 0;
    return 1;
}

static int published_size(size_t size, const size_t *sizes, int count)
{
    int k;
    if (size < sizeof(size_t)) return 0;
    for (k = 0; k < count; ++k)
        if (size == sizes[k]) return 1;
    return 0;
}

subsfm_status sf_struct_check_layouts(const void *caller, const size_t *sizes, int count)
{
    size_t caller_size;
    if (caller == NULL) return SUBSFM_ERR_NULL_POINTER;
    memcpy(&caller_size, caller, sizeof caller_size);
    return published_size(caller_size, sizes, count) ? SUBSFM_OK : SUBSFM_ERR_BAD_STRUCT_SIZE;
}

subsfm_status sf_options_adopt_layouts(void *out, const void *defaults, const void *caller,
                                       const size_t *sizes, int count)
{
    const size_t current_size = sizes[count - 1];
    size_t caller_size;
    subsfm_status st = sf_struct_check_layouts(caller, sizes, count);
    if (st != SUBSFM_OK) return st;
    memcpy(&caller_size, caller, sizeof caller_size);
    memcpy(out, defaults, current_size);
    memcpy(out, caller, caller_size);
    memcpy(out, &current_size, sizeof current_size);
    return SUBSFM_OK;
}

subsfm_status sf_struct_write_layouts(void *caller, const void *full, const size_t *sizes, int count)
{
    size_t caller_size;
    subsfm_status st = sf_struct_check_layouts(caller, sizes, count);
    if (st != SUBSFM_OK) return st;
    memcpy(&caller_size, caller, sizeof caller_size);
    memcpy((unsigned char *)caller + sizeof caller_size, (const unsigned char *)full + sizeof caller_size,
           caller_size - sizeof caller_size);
    return SUBSFM_OK;
}

subsfm_status sf_struct_check(const void *caller, size_t first_size, size_t current_size)
{
    const size_t sizes[2] = { first_size, current_size };
    return sf_struct_check_layouts(caller, sizes, 2);
}

subsfm_status sf_options_adopt(void *out, const void *defaults, size_t current_size,
                               const void *caller, size_t first_size)
{
    size_t caller_size;
    if (caller == NULL) return SUBSFM_ERR_NULL_POINTER;
    memcpy(&caller_size, caller, sizeof caller_size);
    if (caller_size < first_size || caller_size > current_size || caller_size < sizeof(size_t))
        return SUBSFM_ERR_BAD_STRUCT_SIZE;
    memcpy(out, defaults, current_size);
    memcpy(out, caller, caller_size);
    memcpy(out, &current_size, sizeof current_size);
    return SUBSFM_OK;
}

subsfm_status sf_struct_write(void *caller, const void *full, size_t first_size, size_t current_size)
{
    const size_t sizes[2] = { first_size, current_size };
    return sf_struct_write_layouts(caller, full, sizes, 2);
}
