/* fuzz_common.c - the harness's shared helpers (fuzz_common.h). */
#include "fuzz_common.h"
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

unsigned take_byte(reader *r)
{
    if (r->n == 0) return (97u * ++r->past_end + 13u) & 0xFF;
    r->n--;
    return *r->p++;
}

double special_value(unsigned k)
{
    static const double v[] = { 0.0, -0.0, 1e308, -1e308, 1e-308, 1e4, -1e4, 1.0, -1.0, 0.5 };
    switch (k % 13) {
    case 10: return NAN;
    case 11: return INFINITY;
    case 12: return -INFINITY;
    default: return v[k % 10];
    }
}

void fail(const char *what, int status)
{
    fprintf(stderr, "contract violated: %s (status %d: %s)\n", what, status, subsfm_status_string(status));
    abort();
}

void check_status_known(int status)
{
    fuzz_count(FE_STATUS_STRING);
    if (strcmp(subsfm_status_string(status), "unknown subsfm status") == 0) fail("unknown status", status);
}

void *sentinel_buffer(size_t bytes)
{
    void *p = malloc(bytes ? bytes : 1);
    if (!p) abort();
    memset(p, SENTINEL, bytes ? bytes : 1);
    return p;
}

int untouched(const void *p, size_t bytes)
{
    const unsigned char *c = (const unsigned char *)p;
    size_t i;
    for (i = 0; i < bytes; ++i)
        if (c[i] != SENTINEL) return 0;
    return 1;
}

int finite_all(const double *v, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i)
        if (!isfinite(v[i])) return 0;
    return 1;
}

void corrupt(reader *r, double *data, size_t n, size_t stride)
{
    unsigned count = take_byte(r) % 4, k;
    for (k = 0; k < count && n > 0; ++k) {
        unsigned how = take_byte(r) % 4;
        size_t at = ((size_t)take_byte(r) << 8 | take_byte(r)) % n;
        if (how == 0) data[at] = special_value(take_byte(r));
        else if (how == 1 && stride > 0 && n >= 2 * stride) /* duplicate a point/track */
            memcpy(data + (at / stride) * stride, data + ((at / stride + 1) % (n / stride)) * stride,
                   stride * sizeof(double));
        else if (how == 2) data[at] *= 1.0 + (double)(int)(take_byte(r) - 128) / 16.0;
        else data[at] = -data[at];
    }
}

int generate_sb_scene(const subsfm_sb_scene_options *so, double **x, double **Rt, double **Tt, double **Zt)
{
    const size_t nf = (size_t)so->nf, np = (size_t)so->np;
    *x = malloc(nf * np * 2 * sizeof **x);
    *Rt = malloc(nf * 9 * sizeof **Rt);
    *Tt = malloc(nf * 3 * sizeof **Tt);
    *Zt = malloc(np * sizeof **Zt);
    fuzz_count(FE_SB_SCENE_GENERATE);
    return subsfm_sb_scene_generate(*x, *Rt, *Tt, *Zt, NULL, NULL, so);
}

#ifdef SUBSFM_FAULT_INJECTION
extern long sf_fault_countdown;
static long fault_at;
void fuzz_set_fault(long at) { fault_at = at; }
void arm(void) { sf_fault_countdown = fault_at; }
void disarm(void) { sf_fault_countdown = 0; }
#else
void fuzz_set_fault(long at) { (void)at; }
void arm(void) {}
void disarm(void) {}
#endif

static const char *const entry_names[FE_COUNT] = {
    "subsfm_sb_workspace_size", "subsfm_sb_solve", "subsfm_proj_(visible_)workspace_size", "subsfm_proj_solve",
    "subsfm_proj_solve_visible",
    "subsfm_proj_stream_state_size", "subsfm_proj_stream_init", "subsfm_proj_stream_add_frame",
    "subsfm_proj_stream_frames", "subsfm_proj_stream_result", "subsfm_proj_stream_history",
    "subsfm_refine_workspace_size", "subsfm_refine_solve", "subsfm_refine_solve_visible",
    "subsfm_refine_projective_(visible_)workspace_size", "subsfm_refine_projective_solve",
    "subsfm_refine_projective_solve_visible", "subsfm_rotation_error",
    "subsfm_rotation_error_mean", "subsfm_vector_angle_error", "subsfm_translation_error",
    "subsfm_depth_error", "subsfm_normal_error", "subsfm_outliers", "subsfm_sb_scene_generate",
    "subsfm_proj_scene_generate", "subsfm_proj_euclidean_fit", "subsfm_proj_invariant",
    "subsfm_status_string",
};
static unsigned long long executions[FE_COUNT], known_count;
static double known_worst;
static const char *known_what;

static void print_counts(void)
{
    int e;
    for (e = 0; e < FE_COUNT; ++e) fprintf(stderr, "fuzz-executions %s %llu\n", entry_names[e], executions[e]);
    if (known_count > 0)
        fprintf(stderr, "fuzz-known-violations %llu (%s; worst ratio %.3g)\n", known_count, known_what, known_worst);
}

void fuzz_count(int entry)
{
    static int registered;
    if (!registered) {
        registered = 1;
        atexit(print_counts);
    }
    executions[entry]++;
}

void known_violation(const char *what, double ratio)
{
    static int enforce = -1;
    if (enforce < 0) enforce = getenv("SUBSFM_FUZZ_SB_ACCURACY") != NULL;
    if (enforce) fail(what, SUBSFM_OK);
    known_count++;
    known_what = what;
    if (ratio > known_worst) known_worst = ratio;
}
