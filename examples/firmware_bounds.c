/* firmware_bounds.c - the header's compile-time workspace bounds
 * (SUBSFM_*_WORKSPACE_MAX, derived in docs/workspace.md) beside the size
 * queries for typical windows: the README's "Workspace at compile time"
 * tables are its output on x86-64. Exit status 1 if a bound is below its
 * query on this platform (make test and make check-targets run it).
 * Compiled with -Iinclude alone. */
#include <stdio.h>
#include <subsfm.h>

static int failures = 0;

static double kib(size_t bytes) { return (double)bytes / 1024.0; }

/* the query's figure, or -1 (printed "-") when the query refuses the size */
static double queried(subsfm_status st, size_t q) { return st == SUBSFM_OK ? kib(q) : -1.0; }

static void cell(double v)
{
    if (v < 0.0) printf(" - |");
    else printf(" %.1f KiB |", v);
}

static void check(const char *what, int a, int b, subsfm_status st, size_t q, size_t bound)
{
    if (st == SUBSFM_OK && q > bound) {
        fprintf(stderr, "%s %d x %d: query %lu > bound %lu\n", what, a, b, (unsigned long)q,
                (unsigned long)bound);
        ++failures;
    }
}

static size_t larger(size_t a, size_t b) { return a > b ? a : b; }

static void small_baseline_row(int nf, int np)
{
    subsfm_sb_options o;
    subsfm_refine_options ro;
    size_t q_auto = 0, q_general = 0, q_refine = 0, q_planar_refine = 0;
    subsfm_status s_auto, s_general, s_refine, s_planar;
    subsfm_sb_options_init(&o);
    s_auto = subsfm_sb_workspace_size(&q_auto, nf, np, &o);
    o.method = SUBSFM_SB_METHOD_GENERAL;
    o.motion = SUBSFM_MOTION_GENERAL;
    s_general = subsfm_sb_workspace_size(&q_general, nf, np, &o);
    subsfm_refine_options_init(&ro);
    s_refine = subsfm_refine_workspace_size(&q_refine, nf, np, &ro);
    ro.planar = 1;
    s_planar = subsfm_refine_workspace_size(&q_planar_refine, nf, np, &ro);
    check("sb auto", nf, np, s_auto, q_auto, SUBSFM_SB_WORKSPACE_MAX(nf, np));
    check("sb general", nf, np, s_general, q_general, SUBSFM_SB_WORKSPACE_MAX_NONPLANAR(nf, np));
    check("refine", nf, np, s_refine, q_refine, SUBSFM_REFINE_WORKSPACE_MAX(nf, np));
    check("refine planar", nf, np, s_planar, q_planar_refine, SUBSFM_REFINE_WORKSPACE_MAX(nf, np));
    printf("| %d x %d |", nf, np);
    cell(queried(s_auto, q_auto));
    cell(kib(SUBSFM_SB_WORKSPACE_MAX(nf, np)));
    cell(queried(s_general, q_general));
    cell(kib(SUBSFM_SB_WORKSPACE_MAX_NONPLANAR(nf, np)));
    cell(s_refine == SUBSFM_OK || s_planar == SUBSFM_OK
             ? kib(larger(s_refine == SUBSFM_OK ? q_refine : 0, s_planar == SUBSFM_OK ? q_planar_refine : 0))
             : -1.0);
    cell(kib(SUBSFM_REFINE_WORKSPACE_MAX(nf, np)));
    printf("\n");
}

static void projective_row(int m, int n)
{
    subsfm_proj_options o;
    size_t q = 0, q_robust = 0, q_stream = 0, q_refine = 0;
    subsfm_status s, s_robust, s_stream, s_refine;
    subsfm_proj_options_init(&o);
    s = subsfm_proj_workspace_size(&q, m, n, &o);
    o.robust = 1;
    s_robust = subsfm_proj_workspace_size(&q_robust, m, n, &o);
    s_stream = subsfm_proj_stream_state_size(&q_stream, n, m);
    s_refine = subsfm_refine_projective_workspace_size(&q_refine, m, n, NULL);
    check("proj", m, n, s, q, SUBSFM_PROJ_WORKSPACE_MAX(m, n, SUBSFM_PROJ_ACCEL_DEFAULT));
    check("proj robust", m, n, s_robust, q_robust, SUBSFM_PROJ_WORKSPACE_MAX(m, n, SUBSFM_PROJ_ACCEL_DEFAULT));
    check("stream", m, n, s_stream, q_stream, SUBSFM_PROJ_STREAM_STATE_MAX(n, m));
    check("refine projective", m, n, s_refine, q_refine, SUBSFM_REFINE_PROJECTIVE_WORKSPACE_MAX(m, n));
    printf("| %d x %d |", m, n);
    cell(queried(s, q));
    cell(queried(s_robust, q_robust));
    cell(kib(SUBSFM_PROJ_WORKSPACE_MAX(m, n, SUBSFM_PROJ_ACCEL_DEFAULT)));
    cell(queried(s_stream, q_stream));
    cell(kib(SUBSFM_PROJ_STREAM_STATE_MAX(n, m)));
    cell(queried(s_refine, q_refine));
    cell(kib(SUBSFM_REFINE_PROJECTIVE_WORKSPACE_MAX(m, n)));
    printf("\n");
}

int main(void)
{
    static const int sb[][2] = { {3, 20}, {5, 40}, {8, 20}, {6, 100}, {10, 100}, {5, 269}, {8, 1000}, {8, 10000} };
    static const int proj[][2] = { {10, 15}, {10, 50}, {20, 100}, {36, 5000} };
    size_t k;
    printf("| window nf x np | sb AUTO query | SB_WORKSPACE_MAX | sb GENERAL query | SB_..._NONPLANAR | "
           "refine query (larger of general, planar) | REFINE_..._MAX |\n|---|---|---|---|---|---|---|\n");
    for (k = 0; k < sizeof sb / sizeof sb[0]; ++k) small_baseline_row(sb[k][0], sb[k][1]);
    printf("\n| m images x n points | proj query (k = 5) | robust query | PROJ_WORKSPACE_MAX(m, n, 5) | "
           "stream state (capacity m) | PROJ_STREAM_STATE_MAX | refine_projective query | "
           "REFINE_PROJECTIVE_..._MAX |\n|---|---|---|---|---|---|---|---|\n");
    for (k = 0; k < sizeof proj / sizeof proj[0]; ++k) projective_row(proj[k][0], proj[k][1]);
    if (failures) fprintf(stderr, "firmware_bounds: %d bounds below their query\n", failures);
    return failures ? 1 : 0;
}
