/* firmware_window.c - the firmware pattern: a fixed window size, every
 * workspace a static array sized at compile time by the header's
 * SUBSFM_*_WORKSPACE_MAX bounds, no heap, no query needed (it runs here only
 * to show the bound holds). Compiled with -Iinclude alone; built and run by
 * make test and, on i386, armhf and arm64, by make check-targets.
 *
 * A robot would fill x from its tracker; this example draws a paper-000
 * Table 1 window (planar motion, 1 px noise) so that it can print errors.
 * Exit status 0 when both solves succeed. */
#include <stdio.h>
#include <subsfm.h>

#define NF 5  /* frames of the window, the reference included */
#define NP 40 /* tracked points */

#if defined(__GNUC__)
#define ALIGNED __attribute__((aligned(SUBSFM_WORKSPACE_ALIGNMENT)))
#else
#define ALIGNED /* then align the arrays the way your compiler does (16 bytes) */
#endif

/* Any small-baseline method and motion, and either refinement. */
static unsigned char sb_workspace[SUBSFM_SB_WORKSPACE_MAX(NF, NP)] ALIGNED;
static unsigned char refine_workspace[SUBSFM_REFINE_WORKSPACE_MAX(NF, NP)] ALIGNED;

static double x[NF * NP * 2], R_true[NF * 9], T_true[NF * 3], Z_true[NP];
static double R[NF * 9], T[NF * 3], Z[NP], R_ref[NF * 9], T_ref[NF * 3], Z_ref[NP];

static int bound_holds(const char *what, size_t query, size_t bound)
{
    printf("%-10s workspace: query %7lu bytes, static %7lu bytes\n", what, (unsigned long)query,
           (unsigned long)bound);
    return query <= bound;
}

int main(void)
{
    subsfm_sb_scene_options so;
    subsfm_sb_options o;
    subsfm_sb_report rep;
    subsfm_refine_report rrep;
    size_t need = 0;
    double rot = 0.0, tra = 0.0;
    int st;

    subsfm_sb_scene_options_init(&so);
    so.nf = NF;
    so.np = NP;
    so.motion = SUBSFM_MOTION_PLANAR;
    so.noise_px = 1.0;
    so.seed = 4;
    if (subsfm_sb_scene_generate(x, R_true, T_true, Z_true, NULL, NULL, &so) != SUBSFM_OK) return 1;

    subsfm_sb_options_init(&o); /* motion and method AUTO */
    subsfm_sb_report_init(&rep);
    if (subsfm_sb_workspace_size(&need, NF, NP, &o) != SUBSFM_OK ||
        !bound_holds("sb", need, sizeof sb_workspace))
        return 2;
    st = subsfm_sb_solve(R, T, Z, &rep, x, NF, NP, NULL, &o, sb_workspace, sizeof sb_workspace);
    printf("sb_solve: %s, motion %d, method %d, %d iterations\n", subsfm_status_string(st), rep.motion,
           rep.method, rep.iterations);
    if (st < 0) return 3;

    subsfm_refine_report_init(&rrep);
    if (subsfm_refine_workspace_size(&need, NF, NP, NULL) != SUBSFM_OK ||
        !bound_holds("refine", need, sizeof refine_workspace))
        return 4;
    st = subsfm_refine_solve(R_ref, T_ref, Z_ref, NULL, NULL, &rrep, NULL, x, R, T, Z, NULL, NULL, NF, NP,
                             NULL, refine_workspace, sizeof refine_workspace);
    printf("refine_solve: %s, %d iterations, cost %.3g -> %.3g\n", subsfm_status_string(st),
           rrep.iterations, rrep.initial_cost, rrep.final_cost);
    if (st < 0) return 5;

    subsfm_rotation_error_mean(&rot, R_true, R_ref, NF);
    subsfm_translation_error(&tra, T_true, T_ref, NF);
    printf("errors after refinement (deg): rotation %.4f translation %.3f\n", rot, tra);
    return 0;
}
