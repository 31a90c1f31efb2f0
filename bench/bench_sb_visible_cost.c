/* bench_sb_visible_cost.c - the cost of subsfm_sb_solve_visible's default call
 * (robust = AUTO) on windows whose complete tracks are the central ones (issue
 * 13; the scenes of bench_sb_tracks.py --peripheral, with a deterministic
 * leaving frame): np x 8, general motion, tau 0.1-0.2, 1 px; the `keep`
 * tracks nearest the frame-0 centre complete, the others lost from frame
 * 2 + rank % 6 on; the `jumps` innermost tracks jump 20 px from frame 3 on
 * (gross outliers). Prints each solve's status, stages and inlier count;
 * the instructions of the solves alone:
 *
 *   valgrind --tool=callgrind --toggle-collect=subsfm_sb_solve_visible \
 *       --callgrind-out-file=/dev/null build/bench/bench_sb_visible_cost NP KEEP JUMPS SCENES
 */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "subsfm.h"
#include "bench_util.h"

#define NF 8
#define FOCAL 250.0

/* rank[p]: the place of track p by distance from the frame-0 centre (0 = innermost). */
static void radial_ranks(int *rank, const double *x, int np)
{
    int p, q;
    for (p = 0; p < np; ++p) {
        double rp = x[2 * p] * x[2 * p] + x[2 * p + 1] * x[2 * p + 1];
        rank[p] = 0;
        for (q = 0; q < np; ++q) {
            double rq = x[2 * q] * x[2 * q] + x[2 * q + 1] * x[2 * q + 1];
            rank[p] += rq < rp || (rq == rp && q < p);
        }
    }
}

static int solve_one(int np, int keep, int jumps, uint64_t seed)
{
    subsfm_sb_scene_options so;
    subsfm_sb_options o;
    subsfm_sb_report rep;
    double *x = malloc(sizeof(double) * NF * np * 2), *Z = malloc(sizeof(double) * np);
    double *Zo = malloc(sizeof(double) * np), R[NF * 9], T[NF * 3], Ro[NF * 9], To[NF * 3], normal[3], tau;
    unsigned char *vis = malloc((size_t)NF * np), *inl = malloc((size_t)np);
    int *rank = malloc(sizeof(int) * np), p, i, st;
    size_t bytes = 0;
    void *ws;
    subsfm_sb_scene_options_init(&so);
    so.np = np;
    so.nf = NF;
    so.noise_px = 1.0;
    so.seed = seed;
    if (subsfm_sb_scene_generate(x, R, T, Z, normal, &tau, &so) != SUBSFM_OK) return 1;
    radial_ranks(rank, x, np);
    memset(vis, 1, (size_t)NF * np);
    for (p = 0; p < np; ++p) {
        for (i = 2 + rank[p] % (NF - 2); rank[p] >= keep && i < NF; ++i) vis[i * np + p] = 0;
        for (i = 3; rank[p] < jumps && i < NF; ++i) x[(i * np + p) * 2] += 20.0 / FOCAL;
    }
    subsfm_sb_options_init(&o);
    if (subsfm_sb_visible_workspace_size(&bytes, NF, np, &o) != SUBSFM_OK) return 1;
    ws = aligned(bytes);
    subsfm_sb_report_init(&rep);
    st = subsfm_sb_solve_visible(Ro, To, Zo, inl, &rep, x, vis, NF, np, NULL, &o, ws, bytes);
    printf("seed %llu: status %d, stages %d, inliers %d of %d\n", (unsigned long long)seed, st, rep.stages,
           rep.inliers, np);
    free(ws);
    free(x);
    free(Z);
    free(Zo);
    free(vis);
    free(inl);
    free(rank);
    return 0;
}

int main(int argc, char **argv)
{
    int np, keep, jumps, scenes, k;
    if (argc != 5) {
        fprintf(stderr, "usage: %s NP KEEP JUMPS SCENES\n", argv[0]);
        return 2;
    }
    np = atoi(argv[1]);
    keep = atoi(argv[2]);
    jumps = atoi(argv[3]);
    scenes = atoi(argv[4]);
    if (np < 8 || keep < 8 || keep > np || jumps < 0 || jumps > keep || scenes < 1) {
        fprintf(stderr, "need 8 <= KEEP <= NP, 0 <= JUMPS <= KEEP, SCENES >= 1\n");
        return 2;
    }
    for (k = 0; k < scenes; ++k)
        if (solve_one(np, keep, jumps, 5000 + (uint64_t)k) != 0) return 1;
    return 0;
}
