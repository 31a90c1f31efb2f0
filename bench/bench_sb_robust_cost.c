/* bench_sb_robust_cost.c - the cost of subsfm_sb_solve's outlier handling (issue 13):
 * Table 1 scenes (20 x 8, general, tau 0.1-0.2, 1 px), a fraction of the tracks
 * jumping 5-50 px from a random frame on, solved with robust = OFF (the default
 * solve alone), AUTO (the default call: the default solve, the outlier test, the
 * robust stage when it fires) and ALWAYS (the robust stage on every window).
 * Prints the median CPU time per solve of each; for instruction counts run one
 * mode under callgrind and subtract the "none" run (scenes only):
 *
 *   build/bench/bench_sb_robust_cost FRACTION [off|auto|always|none|all] [scenes]
 *   valgrind --tool=callgrind --callgrind-out-file=/dev/null \
 *       build/bench/bench_sb_robust_cost 0.2 auto 10
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "subsfm.h"
#include "bench_util.h"

#define NP 20
#define NF 8
#define FOCAL 250.0

static double uniform(uint64_t *s)
{
    *s = *s * 6364136223846793005ull + 1442695040888963407ull;
    return (double)(*s >> 11) / 9007199254740992.0;
}

static void make(double *x, double *R, double *T, double *Z, int k, double frac)
{
    subsfm_sb_scene_options so;
    uint64_t s = 1000u + (uint64_t)k;
    int q, nbad = (int)(frac * NP + 0.5);
    subsfm_sb_scene_options_init(&so);
    so.noise_px = 1.0;
    so.seed = 1000u + (uint64_t)k;
    if (subsfm_sb_scene_generate(x, R, T, Z, NULL, NULL, &so) != SUBSFM_OK) exit(1);
    for (q = 0; q < nbad; ++q) { /* tracks q * 3 mod NP jump at frame j */
        int p = (q * 7) % NP, j = 1 + (int)(uniform(&s) * (NF - 1)), i;
        double a = 2.0 * 3.141592653589793 * uniform(&s), m = (5.0 + 45.0 * uniform(&s)) / FOCAL;
        for (i = j; i < NF; ++i) {
            x[(i * NP + p) * 2] += m * cos(a);
            x[(i * NP + p) * 2 + 1] += m * sin(a);
        }
    }
}

int main(int argc, char **argv)
{
    static const char *names[3] = { "off", "always", "auto" }; /* robust = 0, 1, 2 */
    double frac = argc > 1 ? atof(argv[1]) : 0.0;
    const char *mode = argc > 2 ? argv[2] : "all";
    int n = argc > 3 ? atoi(argv[3]) : 50, k, r;
    double x[NF * NP * 2], R[NF * 9], T[NF * 3], Z[NP], Rs[NF * 9], Ts[NF * 3], Zs[NP];
    double *times = malloc(sizeof(double) * (size_t)n);
    for (r = 0; r < 3; ++r) {
        subsfm_sb_options o;
        size_t bytes = 0;
        void *ws;
        int fired = 0;
        if (strcmp(mode, "all") != 0 && strcmp(mode, names[r]) != 0) continue;
        subsfm_sb_options_init(&o);
        o.robust = r;
        subsfm_sb_workspace_size(&bytes, NF, NP, &o);
        ws = aligned(bytes);
        for (k = 0; k < n; ++k) {
            subsfm_sb_report rep;
            double t0;
            make(x, R, T, Z, k, frac);
            o.seed = (uint64_t)k;
            subsfm_sb_report_init(&rep);
            t0 = clock_s(CLOCK_THREAD_CPUTIME_ID);
            (void)subsfm_sb_solve(Rs, Ts, Zs, &rep, x, NF, NP, NULL, &o, ws, bytes);
            times[k] = clock_s(CLOCK_THREAD_CPUTIME_ID) - t0;
            fired += (rep.stages & SUBSFM_SB_STAGE_OUTLIERS) != 0;
        }
        qsort(times, (size_t)n, sizeof(double), cmp_double);
        printf("%s: %d scenes at %.0f%% outliers, median %.3f ms per solve, robust stage's answer in %d, "
               "workspace %zu bytes\n", names[r], n, 100.0 * frac, 1e3 * times[n / 2], fired, bytes);
        free(ws);
    }
    if (strcmp(mode, "none") == 0)
        for (k = 0; k < n; ++k) make(x, R, T, Z, k, frac);
    free(times);
    return 0;
}
