/* bench_sb_default.c - the default solve's cost (issue 12): one subsfm_sb_solve
 * (motion and method AUTO, refinement on) per scene or real window, each
 * collected alone and dumped under callgrind (one file per solve), with the
 * answer's figures printed so that two libraries' answers can be compared.
 *
 *   build/bench/bench_sb_default scenes general|planar NP [off|auto]
 *       5 scenes of bench_speed's small-baseline family (8 frames, tau 0.1-0.2,
 *       1 px, seeds 9000..9004);
 *   build/bench/bench_sb_default windows WINDOWS_FILE [off|auto] [K,K,...]
 *       the windows of WINDOWS_FILE (bench/bench_sb_robust_real.py's format:
 *       per window int32 nf, np, then x[nf][np][2]), all or those listed.
 * off|auto: the robust option (default off: the pipeline alone).
 * Prints per solve "K nf np status motion answer_motion cost_after cpu_us converged
 * iterations" (the last two: the answer's refinement met its tolerance; its start's
 * iterations).
 * Instructions: valgrind --tool=callgrind --collect-atstart=no
 *   --callgrind-out-file=cg.out build/bench/bench_sb_default ...; each dump's
 *   "summary:" line is the instruction count of one solve. */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "subsfm.h"
#include "bench_util.h"
#include "bench_callgrind.h"

#define SCENE_FRAMES 8
#define SCENES 5

static int solve_one(int k, const double *x, int nf, int np, int robust)
{
    double *R = malloc(sizeof(double) * 9 * nf), *T = malloc(sizeof(double) * 3 * nf);
    double *Z = malloc(sizeof(double) * np), c0;
    subsfm_sb_options o;
    subsfm_sb_report rep;
    subsfm_status st;
    size_t bytes = 0;
    void *ws;
    subsfm_sb_options_init(&o);
    o.robust = robust;
    subsfm_sb_report_init(&rep);
    if (R == NULL || T == NULL || Z == NULL || subsfm_sb_workspace_size(&bytes, nf, np, &o) != SUBSFM_OK)
        return 2;
    ws = aligned(bytes);
    if (ws == NULL) return 2;
    c0 = clock_s(CLOCK_THREAD_CPUTIME_ID);
    CALLGRIND_TOGGLE_COLLECT;
    st = subsfm_sb_solve(R, T, Z, &rep, x, nf, np, NULL, &o, ws, bytes);
    CALLGRIND_TOGGLE_COLLECT;
    c0 = clock_s(CLOCK_THREAD_CPUTIME_ID) - c0;
    CALLGRIND_DUMP_STATS;
    printf("%d %d %d %d %d %d %.12e %.1f %d %d\n", k, nf, np, (int)st, rep.motion, rep.answer_motion,
           rep.cost_after, 1e6 * c0, rep.converged, rep.iterations);
    free(ws);
    free(R);
    free(T);
    free(Z);
    return 0;
}

static int robust_mode(const char *s)
{
    return s != NULL && strcmp(s, "auto") == 0 ? SUBSFM_SB_ROBUST_AUTO : SUBSFM_SB_ROBUST_OFF;
}

static int run_scenes(const char *motion, int np, int robust)
{
    const int nf = SCENE_FRAMES;
    double *x = malloc(sizeof(double) * 2 * nf * np), *R = malloc(sizeof(double) * 9 * nf);
    double *T = malloc(sizeof(double) * 3 * nf), *Z = malloc(sizeof(double) * np);
    subsfm_sb_scene_options so;
    int s;
    if (x == NULL || R == NULL || T == NULL || Z == NULL) return 2;
    for (s = 0; s < SCENES; ++s) {
        subsfm_sb_scene_options_init(&so);
        so.np = np;
        so.nf = nf;
        so.motion = strcmp(motion, "planar") == 0 ? SUBSFM_MOTION_PLANAR : SUBSFM_MOTION_GENERAL;
        so.tau_min = 0.1;
        so.tau_max = 0.2;
        so.noise_px = 1.0;
        so.seed = 9000u + (unsigned)s;
        if (subsfm_sb_scene_generate(x, R, T, Z, NULL, NULL, &so) != SUBSFM_OK) return 2;
        if (solve_one(s, x, nf, np, robust) != 0) return 2;
    }
    free(x);
    free(R);
    free(T);
    free(Z);
    return 0;
}

/* Whether window k is in the comma-separated list (NULL: every window). */
static int listed(const char *list, int k)
{
    const char *p = list;
    if (list == NULL) return 1;
    while (*p) {
        if (atoi(p) == k) return 1;
        p = strchr(p, ',');
        if (p == NULL) break;
        ++p;
    }
    return 0;
}

static int run_windows(const char *path, int robust, const char *list)
{
    FILE *f = fopen(path, "rb");
    int head[2], k = 0, rc = 0;
    if (f == NULL) return 2;
    while (rc == 0 && fread(head, sizeof(int), 2, f) == 2) {
        const int nf = head[0], np = head[1];
        const size_t nx = (size_t)nf * np * 2;
        double *x = malloc(sizeof(double) * nx);
        if (x == NULL || fread(x, sizeof(double), nx, f) != nx) rc = 2;
        else if (listed(list, k)) rc = solve_one(k, x, nf, np, robust);
        free(x);
        ++k;
    }
    fclose(f);
    return rc;
}

int main(int argc, char **argv)
{
    if (argc >= 4 && strcmp(argv[1], "scenes") == 0)
        return run_scenes(argv[2], atoi(argv[3]), robust_mode(argc > 4 ? argv[4] : NULL));
    if (argc >= 3 && strcmp(argv[1], "windows") == 0)
        return run_windows(argv[2], robust_mode(argc > 3 ? argv[3] : NULL), argc > 4 ? argv[4] : NULL);
    fprintf(stderr, "usage: %s scenes general|planar NP [off|auto]\n"
                    "       %s windows WINDOWS_FILE [off|auto] [K,K,...]\n", argv[0], argv[0]);
    return 2;
}
