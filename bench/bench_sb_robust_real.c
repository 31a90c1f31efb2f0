/* bench_sb_robust_real.c - one subsfm_sb_solve per real window, for instruction
 * counts under callgrind (bench/bench_sb_robust_real.py writes the windows and
 * runs this): each solve is collected alone and dumped (one callgrind file per
 * window) when valgrind's client requests are available; without them it runs
 * and prints the same lines (for a check outside valgrind).
 *
 *   build/bench/bench_sb_robust_real WINDOWS_FILE off|auto
 * WINDOWS_FILE: per window int32 nf, np, then x[nf][np][2] doubles. Prints
 * "window K FIRED" per window (FIRED: 1 when the robust stage's answer came back). */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "subsfm.h"
#include "bench_util.h"
#include "bench_callgrind.h"

int main(int argc, char **argv)
{
    FILE *f;
    int head[2], k = 0;
    if (argc < 3) {
        fprintf(stderr, "usage: %s WINDOWS_FILE off|auto\n", argv[0]);
        return 2;
    }
    f = fopen(argv[1], "rb");
    if (f == NULL) return 2;
    while (fread(head, sizeof(int), 2, f) == 2) {
        const int nf = head[0], np = head[1];
        const size_t nx = (size_t)nf * np * 2;
        double *x = malloc(sizeof(double) * nx), *R = malloc(sizeof(double) * 9 * nf);
        double *T = malloc(sizeof(double) * 3 * nf), *Z = malloc(sizeof(double) * np);
        subsfm_sb_options o;
        subsfm_sb_report rep;
        size_t bytes = 0;
        void *ws;
        if (x == NULL || R == NULL || T == NULL || Z == NULL || fread(x, sizeof(double), nx, f) != nx) return 2;
        subsfm_sb_options_init(&o);
        o.robust = strcmp(argv[2], "off") == 0 ? SUBSFM_SB_ROBUST_OFF : SUBSFM_SB_ROBUST_AUTO;
        subsfm_sb_report_init(&rep);
        if (subsfm_sb_workspace_size(&bytes, nf, np, &o) != SUBSFM_OK) return 2;
        ws = aligned(bytes);
        CALLGRIND_TOGGLE_COLLECT;
        (void)subsfm_sb_solve(R, T, Z, &rep, x, nf, np, NULL, &o, ws, bytes);
        CALLGRIND_TOGGLE_COLLECT;
        CALLGRIND_DUMP_STATS;
        printf("window %d %d\n", k++, (rep.stages & SUBSFM_SB_STAGE_OUTLIERS) != 0);
        free(ws);
        free(x);
        free(R);
        free(T);
        free(Z);
    }
    fclose(f);
    return 0;
}
