/*
 * fuzz_common.h - what the libFuzzer harness's files share (tests/fuzz/):
 * the input reader, the corruptions, the contract checks, the fault
 * injection switch and the count of executions per public entry point.
 */
#ifndef SUBSFM_FUZZ_COMMON_H
#define SUBSFM_FUZZ_COMMON_H

#include <stddef.h>
#include <stdint.h>
#include "subsfm.h"

#define SENTINEL 0x5A

/* The input's bytes; once they run out, take_byte() goes on with a fixed
 * sequence (so that a short input still reaches a solve of a valid size). */
typedef struct reader { const uint8_t *p; size_t n; unsigned past_end; } reader;

unsigned take_byte(reader *r);
double special_value(unsigned k);   /* 0, +-1e308, 1e-308, +-1e4, +-1, 0.5, NaN, +-Inf */
void fail(const char *what, int status);
void check_status_known(int status);
void *sentinel_buffer(size_t bytes); /* malloc'ed, every byte SENTINEL */
int untouched(const void *p, size_t bytes);
int finite_all(const double *v, size_t n);
/* Writes special values, duplicates (rows of `stride`), scalings or sign
 * flips into data[n] at places the input chooses. */
void corrupt(reader *r, double *data, size_t n, size_t stride);
/* x, R, T, Z of a small-baseline scene, malloc'ed (the caller frees them
 * whatever the status), from the library's generator. */
int generate_sb_scene(const subsfm_sb_scene_options *so, double **x, double **Rt, double **Tt, double **Zt);

/* Fault injection (built with -DSUBSFM_FAULT_INJECTION): fuzz_set_fault()
 * takes the kernel call to fail from the input; arm() arms it for the next
 * library call, disarm() clears it (generators and checks). */
void fuzz_set_fault(long at);
void arm(void);
void disarm(void);

/* Executions per public entry point, printed by check-fuzz at the end. */
enum fuzz_entry {
    FE_SB_WORKSPACE, FE_SB_SOLVE, FE_PROJ_WORKSPACE, FE_PROJ_SOLVE, FE_PROJ_SOLVE_VISIBLE, FE_STREAM_STATE_SIZE,
    FE_STREAM_INIT, FE_STREAM_ADD_FRAME, FE_STREAM_FRAMES, FE_STREAM_RESULT, FE_STREAM_HISTORY,
    FE_REFINE_WORKSPACE, FE_REFINE_SOLVE, FE_REFINE_VISIBLE, FE_REFINE_PROJ_WORKSPACE,
    FE_REFINE_PROJ_SOLVE, FE_REFINE_PROJ_VISIBLE, FE_ROTATION_ERROR, FE_ROTATION_ERROR_MEAN, FE_VECTOR_ANGLE_ERROR,
    FE_TRANSLATION_ERROR, FE_DEPTH_ERROR, FE_NORMAL_ERROR, FE_OUTLIERS, FE_SB_SCENE_GENERATE,
    FE_PROJ_SCENE_GENERATE, FE_PROJ_EUCLIDEAN_FIT, FE_PROJ_INVARIANT, FE_STATUS_STRING,
    FE_COUNT
};
void fuzz_count(int entry);
/* An accuracy contract that is known not to hold yet (see tests/fuzz/known/):
 * counted and reported, and enforced only with SUBSFM_FUZZ_SB_ACCURACY=1. */
void known_violation(const char *what, double ratio);

void fuzz_small_baseline(reader *r);
void fuzz_projective(reader *r, int stream);
void fuzz_refine(reader *r);
void fuzz_refine_projective(reader *r);
void fuzz_eval(reader *r);

#endif /* SUBSFM_FUZZ_COMMON_H */
