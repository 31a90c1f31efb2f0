/* lm_kernels.h - what the refinement engine's kernels share (lm_schur.c,
 * lm_panels.c): forced inlining and GCC's two-lane vectors. Internal. */
#ifndef SUBSFM_REFINE_LM_KERNELS_H
#define SUBSFM_REFINE_LM_KERNELS_H

#include <string.h>

/* Forced inlining, so that the kernels below are compiled once per constant
 * slot count (their loops then have fixed trip counts and vectorise). */
#if defined(__GNUC__)
#define SF_KERNEL static inline __attribute__((always_inline))
#else
#define SF_KERNEL static inline
#endif

/* KERNEL(args..., n) with n a constant for the slot counts of the problems:
 * 6 (calibrated), 8 (planar, padded), 12 (projective, padded); any other
 * count works too, with the loops not unrolled. */
#define SF_BY_SLOT_COUNT(n, KERNEL, ...)                                                     \
    switch (n) {                                                                            \
    case 6: KERNEL(__VA_ARGS__, 6); break;                                                  \
    case 8: KERNEL(__VA_ARGS__, 8); break;                                                  \
    case 12: KERNEL(__VA_ARGS__, 12); break;                                                \
    default: KERNEL(__VA_ARGS__, n); break;                                                 \
    }

#if defined(__GNUC__) && (defined(__SSE2__) || defined(__aarch64__))
/* Two-lane vectors (GCC's vector extension: SSE2 on x86, NEON on aarch64;
 * targets without two-lane double vectors (i686 without SSE2, armhf,
 * Cortex-M) use the scalar loops). Each kernel below does the same
 * operations in the same order in its vector and scalar forms, so the same
 * bits. Loads and stores go through memcpy, which compiles to unaligned
 * vector moves. */
typedef double sf_v2 __attribute__((vector_size(16)));
#define SF_HAVE_V2 1

SF_KERNEL sf_v2 load2(const double *p)
{
    sf_v2 v;
    memcpy(&v, p, sizeof v);
    return v;
}

SF_KERNEL void store2(double *p, sf_v2 v) { memcpy(p, &v, sizeof v); }
#endif

#endif /* SUBSFM_REFINE_LM_KERNELS_H */
