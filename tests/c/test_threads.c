/* test_threads.c - the header's thread contract: any number of threads may
 * solve at once, each with its own workspace, and get the bits a serial solve
 * gets. THREADS threads run ROUNDS rounds; in each round thread t runs solve
 * kind (t + round) mod KINDS, so different solvers run side by side, over a
 * workspace refilled with a pattern of its own. Every result (statuses, every
 * output array, the reports) is compared byte for byte with the serial one.
 * make check-tsan runs this suite under ThreadSanitizer.
 * SUBSFM_THREAD_ROUNDS overrides ROUNDS (make check-targets under qemu).
 * A second case measures each solve's stack, LAPACK and BLAS included: the
 * solve runs in a thread on a painted stack of our own, and the bytes it
 * touched are counted. */
#define _POSIX_C_SOURCE 200809L
#include "testutil.h"
#include <pthread.h>

#define THREADS 4
#define ROUNDS 200
#define SB_NP 20
#define SB_NF 8
#define PJ_N 20
#define PJ_M 8
#define OUT_DOUBLES 512

enum kind { SB_GENERAL, SB_PLANAR, SB_LINEAR, PROJ_BATCH, PROJ_STREAM, REFINE, REFINE_PROJ, KINDS };

/* The inputs every thread reads (never written after set-up). */
typedef struct inputs {
    double x[3][SB_NF * SB_NP * 2], R[SB_NF * 9], T[SB_NF * 3], Z[SB_NP];
    double u[PJ_M * PJ_N * 2], P[PJ_M * 12], X[4 * PJ_N];
    size_t ws_bytes;
} inputs;

/* Everything one solve returns, compared with memcmp. */
typedef struct result {
    int status, count;
    double out[OUT_DOUBLES];
} result;

static inputs in;
static result serial[KINDS];

static void scenes(void)
{
    static const int motions[3] = {SUBSFM_MOTION_GENERAL, SUBSFM_MOTION_PLANAR, SUBSFM_MOTION_LINEAR};
    subsfm_sb_scene_options so;
    subsfm_proj_scene_options po;
    int k;
    /* the general scene last: its truth is the refinement's start */
    for (k = 2; k >= 0; --k) {
        subsfm_sb_scene_options_init(&so);
        so.np = SB_NP;
        so.nf = SB_NF;
        so.motion = motions[k];
        so.noise_px = 1.0;
        so.seed = 11 + (uint64_t)k;
        ck_assert_int_eq(subsfm_sb_scene_generate(in.x[k], in.R, in.T, in.Z, NULL, NULL, &so), SUBSFM_OK);
    }
    subsfm_proj_scene_options_init(&po);
    po.n = PJ_N;
    po.m = PJ_M;
    po.noise_px = 0.5;
    po.seed = 5;
    ck_assert_int_eq(subsfm_proj_scene_generate(in.u, in.P, in.X, &po), SUBSFM_OK);
}

static size_t workspace_bytes(void)
{
    static const int methods[3] = {SUBSFM_SB_METHOD_AUTO, SUBSFM_SB_METHOD_HYBRID, SUBSFM_SB_METHOD_LINEAR};
    subsfm_sb_options o;
    size_t b, most = 0;
    int k;
    for (k = 0; k < 3; ++k) {
        subsfm_sb_options_init(&o);
        o.method = methods[k];
        ck_assert_int_eq(subsfm_sb_workspace_size(&b, SB_NF, SB_NP, &o), SUBSFM_OK);
        if (b > most) most = b;
    }
    ck_assert_int_eq(subsfm_proj_workspace_size(&b, PJ_M, PJ_N, NULL), SUBSFM_OK);
    if (b > most) most = b;
    ck_assert_int_eq(subsfm_proj_stream_state_size(&b, PJ_N, PJ_M), SUBSFM_OK);
    if (b > most) most = b;
    ck_assert_int_eq(subsfm_refine_workspace_size(&b, SB_NF, SB_NP, NULL), SUBSFM_OK);
    if (b > most) most = b;
    ck_assert_int_eq(subsfm_refine_projective_workspace_size(&b, PJ_M, PJ_N, NULL), SUBSFM_OK);
    if (b > most) most = b;
    return most;
}

static void solve_sb(result *r, int k, int method, void *ws)
{
    subsfm_sb_options o;
    subsfm_sb_report rep;
    double *R = r->out, *T = R + SB_NF * 9, *Z = T + SB_NF * 3;
    memset(&rep, 0, sizeof rep); /* padding bytes too: the report is compared whole */
    subsfm_sb_options_init(&o);
    subsfm_sb_report_init(&rep);
    o.method = method;
    r->status = subsfm_sb_solve(R, T, Z, &rep, in.x[k], SB_NF, SB_NP, NULL, &o, ws, in.ws_bytes);
    r->count = rep.iterations;
    memcpy(Z + SB_NP, &rep, sizeof rep);
}

static void solve_proj(result *r, void *ws)
{
    subsfm_proj_info info;
    double *P = r->out, *X = P + PJ_M * 12, *depths = X + 4 * PJ_N;
    memset(&info, 0, sizeof info);
    info.struct_size = sizeof info;
    r->status = subsfm_proj_solve(P, X, depths, NULL, &info, in.u, PJ_M, PJ_N, NULL, ws, in.ws_bytes);
    r->count = info.iterations;
    memcpy(depths + PJ_M * PJ_N, &info, sizeof info);
}

static void solve_stream(result *r, void *ws)
{
    subsfm_proj_info info;
    double *P = r->out, *X = P + PJ_M * 12;
    int i, st = subsfm_proj_stream_init(ws, in.ws_bytes, PJ_N, PJ_M, NULL);
    for (i = 0; i < PJ_M && st == SUBSFM_OK; ++i)
        st = subsfm_proj_stream_add_frame(ws, in.u + (size_t)i * PJ_N * 2, PJ_N);
    memset(&info, 0, sizeof info);
    info.struct_size = sizeof info;
    if (st == SUBSFM_OK) st = subsfm_proj_stream_result(P, X, NULL, &info, ws);
    r->status = st;
    r->count = i;
    memcpy(X + 4 * PJ_N, &info, sizeof info);
}

static void solve_refine(result *r, void *ws)
{
    subsfm_refine_report rep;
    double *R = r->out, *T = R + SB_NF * 9, *Z = T + SB_NF * 3;
    memset(&rep, 0, sizeof rep);
    subsfm_refine_report_init(&rep);
    r->status = subsfm_refine_solve(R, T, Z, NULL, NULL, &rep, NULL, in.x[0], in.R, in.T, in.Z, NULL,
                                    NULL, SB_NF, SB_NP, NULL, ws, in.ws_bytes);
    r->count = rep.iterations;
    memcpy(Z + SB_NP, &rep, sizeof rep);
}

static void solve_refine_projective(result *r, void *ws)
{
    subsfm_refine_report rep;
    double *P = r->out, *X = P + PJ_M * 12;
    memset(&rep, 0, sizeof rep);
    subsfm_refine_report_init(&rep);
    r->status = subsfm_refine_projective_solve(P, X, &rep, NULL, in.u, in.P, in.X, PJ_M, PJ_N, NULL,
                                               ws, in.ws_bytes);
    r->count = rep.iterations;
    memcpy(X + 4 * PJ_N, &rep, sizeof rep);
}

/* Solve kind k over ws, first filled with `fill`. */
static void run_kind(result *r, int k, void *ws, unsigned char fill)
{
    memset(r, 0, sizeof *r);
    memset(ws, fill, in.ws_bytes);
    switch (k) {
    case SB_GENERAL: solve_sb(r, 0, SUBSFM_SB_METHOD_AUTO, ws); break;
    case SB_PLANAR: solve_sb(r, 1, SUBSFM_SB_METHOD_HYBRID, ws); break;
    case SB_LINEAR: solve_sb(r, 2, SUBSFM_SB_METHOD_LINEAR, ws); break;
    case PROJ_BATCH: solve_proj(r, ws); break;
    case PROJ_STREAM: solve_stream(r, ws); break;
    case REFINE: solve_refine(r, ws); break;
    default: solve_refine_projective(r, ws); break;
    }
}

typedef struct worker {
    int id, rounds, mismatches, solves;
    double largest_difference; /* of the output arrays, over the mismatches */
    tu_buffer ws;
} worker;

static void *work(void *arg)
{
    worker *w = (worker *)arg;
    result r;
    int round;
    for (round = 0; round < w->rounds; ++round) {
        int k = (w->id + round) % KINDS;
        run_kind(&r, k, w->ws.ptr, (unsigned char)(17 * w->id + round));
        ++w->solves;
        if (memcmp(&r, &serial[k], sizeof r) != 0) {
            double d = tu_max_abs_diff(r.out, serial[k].out, OUT_DOUBLES);
            ++w->mismatches;
            if (!(d <= w->largest_difference)) w->largest_difference = d;
        }
    }
    return NULL;
}

static int rounds(void)
{
    const char *e = getenv("SUBSFM_THREAD_ROUNDS");
    int n = e ? atoi(e) : ROUNDS;
    return n > 0 ? n : ROUNDS;
}

START_TEST(concurrent_solves_match_serial_bits)
{
    worker w[THREADS];
    pthread_t th[THREADS];
    tu_buffer ws;
    int k, t, total = 0;
    scenes();
    in.ws_bytes = workspace_bytes();
    ws = tu_alloc(in.ws_bytes, 0);
    for (k = 0; k < KINDS; ++k) {
        run_kind(&serial[k], k, ws.ptr, 0);
        /* every kind solves (a failed solve would compare trivially) */
        ck_assert_msg(serial[k].status >= 0, "kind %d: status %d", k, serial[k].status);
    }
    tu_free(&ws);
    for (t = 0; t < THREADS; ++t) {
        w[t].id = t;
        w[t].rounds = rounds();
        w[t].mismatches = w[t].solves = 0;
        w[t].largest_difference = 0.0;
        w[t].ws = tu_alloc(in.ws_bytes, 0);
        ck_assert_int_eq(pthread_create(&th[t], NULL, work, &w[t]), 0);
    }
    for (t = 0; t < THREADS; ++t) ck_assert_int_eq(pthread_join(th[t], NULL), 0);
    for (t = 0; t < THREADS; ++t) {
        ck_assert_msg(w[t].mismatches == 0, "thread %d: %d of %d solves differ from serial (by %g)",
                      t, w[t].mismatches, w[t].solves, w[t].largest_difference);
        total += w[t].solves;
        tu_free(&w[t].ws);
    }
    ck_assert_int_eq(total, THREADS * rounds());
}
END_TEST

#define STACK_BYTES ((size_t)1 << 20)
#define STACK_PAINT 0xA5
#define STACK_LIMIT ((size_t)128 * 1024) /* asserted: what a firmware thread must give a solve */

typedef struct stack_job { int kind; void *ws; result r; } stack_job;

static void *solve_on_stack(void *arg)
{
    stack_job *j = (stack_job *)arg;
    if (j->kind >= 0) run_kind(&j->r, j->kind, j->ws, 0);
    return NULL;
}

/* Bytes of a painted stack that a thread running kind (-1: nothing) touched. */
static size_t stack_touched(int kind, void *ws)
{
    unsigned char *raw = (unsigned char *)malloc(STACK_BYTES + 4096), *stack;
    pthread_attr_t attr;
    pthread_t th;
    stack_job j;
    size_t i;
    ck_assert_ptr_nonnull(raw);
    stack = (unsigned char *)(((uintptr_t)raw + 4095u) & ~(uintptr_t)4095u);
    memset(stack, STACK_PAINT, STACK_BYTES);
    j.kind = kind;
    j.ws = ws;
    ck_assert_int_eq(pthread_attr_init(&attr), 0);
    ck_assert_int_eq(pthread_attr_setstack(&attr, stack, STACK_BYTES), 0);
    ck_assert_int_eq(pthread_create(&th, &attr, solve_on_stack, &j), 0);
    ck_assert_int_eq(pthread_join(th, NULL), 0);
    pthread_attr_destroy(&attr);
    for (i = 0; i < STACK_BYTES && stack[i] == STACK_PAINT; ++i) continue;
    free(raw);
    if (kind >= 0) ck_assert_int_ge(j.r.status, 0);
    return STACK_BYTES - i;
}

START_TEST(each_solve_fits_a_small_stack)
{
    static const char *names[KINDS] = {"sb general", "sb planar (hybrid)", "sb linear", "proj batch",
                                       "proj stream", "refine", "refine projective"};
    tu_buffer ws;
    size_t base, used;
    int k;
    scenes();
    in.ws_bytes = workspace_bytes();
    ws = tu_alloc(in.ws_bytes, 0);
    base = stack_touched(-1, ws.ptr); /* the thread's own start-up and TLS */
    for (k = 0; k < KINDS; ++k) {
        used = stack_touched(k, ws.ptr) - base;
        fprintf(stderr, "stack of one solve, LAPACK and BLAS included: %-20s %6lu bytes\n", names[k],
                (unsigned long)used);
        ck_assert_msg(used < STACK_LIMIT, "%s used %lu bytes of stack", names[k], (unsigned long)used);
    }
    tu_free(&ws);
}
END_TEST

static Suite *threads_suite(void)
{
    Suite *s = suite_create("threads");
    TCase *tc = tcase_create("threads");
    tcase_set_timeout(tc, 1800);
    tcase_add_test(tc, concurrent_solves_match_serial_bits);
    tcase_add_test(tc, each_solve_fits_a_small_stack);
    suite_add_tcase(s, tc);
    return s;
}

int main(void) { return tu_run_suite(threads_suite()); }
