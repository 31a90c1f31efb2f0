/*
 * core.h - internal services shared by every capability: the workspace arena,
 * overflow-checked size arithmetic, input checks, the seeded RNG, the LAPACK
 * layer and small 3-vector / 3x3 helpers. Nothing here is exported.
 */
#ifndef SUBSFM_CORE_H
#define SUBSFM_CORE_H

#include <stddef.h>
#include <stdint.h>
#include "subsfm.h"

#if defined(__GNUC__)
#define SF_INTERNAL __attribute__((visibility("hidden")))
#else
#define SF_INTERNAL
#endif

/* ---- Overflow-checked size arithmetic ------------------------------------ */
/* Each returns a*b or a+b, or sets *overflow and returns 0. *overflow is only
 * ever set, never cleared, so a chain of calls needs one check at its end. */
SF_INTERNAL size_t sf_size_mul(size_t a, size_t b, int *overflow);
SF_INTERNAL size_t sf_size_add(size_t a, size_t b, int *overflow);
SF_INTERNAL size_t sf_size_mul3(size_t a, size_t b, size_t c, int *overflow);

/* ---- Workspace arena ------------------------------------------------------
 * An arena hands out slices of one caller buffer, each aligned to
 * SUBSFM_WORKSPACE_ALIGNMENT bytes relative to a base that must itself be so
 * aligned. With base == NULL the arena only measures: every request returns
 * NULL and advances `used`, so that one layout function serves both the size
 * query and the solver (STYLE.md, Memory).
 *
 * Layout of the buffer, as zstd's workspace manager (lib/compress/zstd_cwksp.h)
 * draws its own:
 *     [region 0][pad][redzone][region 1][pad][redzone] ... [unused]
 * pad: the rounding of each region up to the alignment; redzone:
 * SF_ARENA_REDZONE bytes, 0 in an ordinary build and 32 under AddressSanitizer
 * (SUBSFM_ASAN or __SANITIZE_ADDRESS__), so that the size query counts them in
 * that build only. A guarded arena (sf_arena_init_guarded, under ASan) poisons
 * the whole buffer and unpoisons each region as it is carved, so an overrun
 * that reaches outside a region but stays inside the workspace is caught;
 * sf_arena_release unpoisons the buffer again before it goes back to the
 * caller. Nested arenas over a region (sub-arenas) are not guarded. */
#if defined(SUBSFM_ASAN) || defined(__SANITIZE_ADDRESS__)
#define SF_ARENA_REDZONE 32
#else
#define SF_ARENA_REDZONE 0
#endif

typedef struct sf_arena {
    unsigned char *base;   /* NULL while measuring */
    size_t capacity;       /* bytes available at base */
    size_t used;           /* bytes handed out so far, padding included */
    int overflow;          /* set when a request does not fit in size_t */
    int exhausted;         /* set when a request does not fit in capacity */
    int guarded;           /* poisons the gaps (ASan builds) */
} sf_arena;

SF_INTERNAL void sf_arena_measure(sf_arena *a);
SF_INTERNAL void sf_arena_init(sf_arena *a, void *base, size_t capacity);
SF_INTERNAL void sf_arena_init_guarded(sf_arena *a, void *base, size_t capacity);
SF_INTERNAL void sf_arena_release(sf_arena *a);
/* A measuring or carving arena over `doubles` doubles at `region` (NULL:
 * measuring): the scratch carves of one step, laid out by the same code in
 * the size query and in the solve. */
SF_INTERNAL void sf_arena_sub(sf_arena *a, double *region, size_t doubles);
SF_INTERNAL void *sf_arena_bytes(sf_arena *a, size_t count, size_t elem_size);
SF_INTERNAL double *sf_arena_doubles(sf_arena *a, size_t count);
SF_INTERNAL int *sf_arena_ints(sf_arena *a, size_t count);
/* Bytes a measuring arena has counted, or SIZE_MAX after an overflow. */
SF_INTERNAL size_t sf_arena_total(const sf_arena *a);
/* SUBSFM_OK, or the status for an unusable buffer: NULL, misaligned, shorter
 * than `needed`, or `needed` itself SIZE_MAX (overflow). */
SF_INTERNAL subsfm_status sf_workspace_check(const void *buf, size_t size, size_t needed);

/* ---- Structs that only grow ------------------------------------------------
 * An options or report struct starts with its struct_size. A library accepts
 * exactly the sizes it has published: the first layout (first_size) and the
 * current one (current_size); any other value - one between the two tears a
 * field in half - is SUBSFM_ERR_BAD_STRUCT_SIZE. A struct that has grown
 * more than once lists every published size (the *_layouts variants).
 *
 * sf_options_adopt (the lenient form: any size from first_size to
 * current_size; its callers check their published sizes first, as
 * projective does, or use sf_options_adopt_layouts): `defaults` holds the
 * current layout (current_size bytes)
 * filled by the *_init() function; `caller` is the caller's struct. A caller
 * compiled against the first layout gets its own fields and the defaults for
 * the fields it does not know. Writes the merged struct to `out`
 * (current_size bytes) and returns SUBSFM_OK, or SUBSFM_ERR_NULL_POINTER /
 * SUBSFM_ERR_BAD_STRUCT_SIZE.
 * sf_struct_check: the same size rule for a struct the library will write
 * (a report): SUBSFM_OK, SUBSFM_ERR_NULL_POINTER or SUBSFM_ERR_BAD_STRUCT_SIZE.
 * sf_struct_write: copies the caller's layout's part of `full` (the current
 * layout) into `caller`, keeping its struct_size; writes nothing and returns
 * SUBSFM_ERR_BAD_STRUCT_SIZE for a size sf_struct_check refuses. */
SF_INTERNAL subsfm_status sf_options_adopt(void *out, const void *defaults, size_t current_size,
                                           const void *caller, size_t first_size);
SF_INTERNAL subsfm_status sf_struct_check(const void *caller, size_t first_size, size_t current_size);
SF_INTERNAL subsfm_status sf_struct_write(void *caller, const void *full, size_t first_size,
                                          size_t current_size);
/* The same with the published sizes listed: sizes[0..count) ascending, the
 * last one the current layout. */
SF_INTERNAL subsfm_status sf_struct_check_layouts(const void *caller, const size_t *sizes, int count);
SF_INTERNAL subsfm_status sf_options_adopt_layouts(void *out, const void *defaults, const void *caller,
                                                   const size_t *sizes, int count);
SF_INTERNAL subsfm_status sf_struct_write_layouts(void *caller, const void *full, const size_t *sizes,
                                                  int count);

/* ---- Input checks ---------------------------------------------------------- */
/* 1 when all n values are finite. */
SF_INTERNAL int sf_all_finite(const double *v, size_t n);
/* 1 when all n values are finite and positive (depths in front of a camera). */
SF_INTERNAL int sf_all_positive_finite(const double *v, size_t n);

/* ---- Sorting without allocation -------------------------------------------
 * idx[0..n-1] := 0..n-1 sorted so that less(ctx, idx[i+1], idx[i]) is false
 * for every i (heapsort: O(n log n), not stable, no scratch). */
typedef int (*sf_index_less)(const void *ctx, int a, int b);
SF_INTERNAL void sf_sort_indices(int *idx, int n, sf_index_less less, const void *ctx);

/* ---- Seeded random numbers --------------------------------------------------
 * xoshiro256** (Blackman and Vigna) seeded through splitmix64: the same seed
 * gives the same sequence on every platform. Normal deviates use the
 * Box-Muller transform, one deviate per two uniforms (no cached state). */
typedef struct sf_rng { uint64_t s[4]; } sf_rng;
SF_INTERNAL void sf_rng_seed(sf_rng *r, uint64_t seed);
SF_INTERNAL uint64_t sf_rng_next(sf_rng *r);
SF_INTERNAL double sf_rng_uniform(sf_rng *r);            /* in [0, 1) */
SF_INTERNAL double sf_rng_uniform_in(sf_rng *r, double lo, double hi);
SF_INTERNAL double sf_rng_normal(sf_rng *r);             /* N(0, 1) */
SF_INTERNAL void sf_rng_unit_vector3(sf_rng *r, double v[3]); /* uniform on S^2 */

/* ---- n-vectors --------------------------------------------------------------- */
/* sum_k a[k] b[k], and its square root for b = a (no scaling: for values of
 * ordinary magnitude). */
SF_INTERNAL double sf_dot(const double *a, const double *b, size_t n);
SF_INTERNAL double sf_norm(const double *v, size_t n);

/* ---- 3-vectors and 3x3 matrices (row-major double[9]) ---------------------- */
SF_INTERNAL double sf_dot3(const double a[3], const double b[3]);
SF_INTERNAL double sf_norm3(const double a[3]);
SF_INTERNAL void sf_cross3(double out[3], const double a[3], const double b[3]);
SF_INTERNAL void sf_mat3_identity(double m[9]);
SF_INTERNAL void sf_mat3_mul(double out[9], const double a[9], const double b[9]);    /* a b */
SF_INTERNAL void sf_mat3_mul_at_b(double out[9], const double a[9], const double b[9]); /* a^T b */
SF_INTERNAL void sf_mat3_mul_a_bt(double out[9], const double a[9], const double b[9]); /* a b^T */
SF_INTERNAL void sf_mat3_apply(double out[3], const double m[9], const double v[3]);   /* m v */
SF_INTERNAL void sf_mat3_apply_t(double out[3], const double m[9], const double v[3]); /* m^T v */
SF_INTERNAL double sf_mat3_det(const double m[9]);
/* exp([w]_x): the rotation by angle |w| about w (Rodrigues). */
SF_INTERNAL void sf_rotation_exp(double R[9], const double w[3]);
/* w with exp([w]_x) = R, |w| in [0, pi]; accurate near 0 and near pi. */
SF_INTERNAL void sf_rotation_log(double w[3], const double R[9]);
/* Angle of the rotation R in radians, from atan2(|sin|, cos): accurate near 0. */
SF_INTERNAL double sf_rotation_angle(const double R[9]);
/* The rotation nearest to M in the Frobenius norm (orthogonal Procrustes with
 * det = +1), from the SVD of M. Returns SUBSFM_ERR_LAPACK on SVD failure. */
SF_INTERNAL subsfm_status sf_nearest_rotation(double R[9], const double M[9]);

#endif /* SUBSFM_CORE_H */
