/* bench_refine_stop.c - what the statistical stop of the calibrated refinement
 * (subsfm_refine_options.uncertainty_tolerance, docs/refine.md) costs in accuracy
 * and saves in attempts, on generated scenes (subsfm_sb_scene_generate, Table 1
 * settings but for the sizes and noise levels below, f = 250 px). Each scene is
 * refined twice from the same start, with the default tolerance and with 0 (the
 * exact minimum F*), and the table gives per configuration:
 *   - the attempts of both (medians) and how often the stop fired;
 *   - d = sqrt((F - F*) / s2), s2 = F* / dof: the distance of the result from the
 *     exact minimum in the metric of the estimate's covariance s2 (J^T J)^{-1}
 *     (for a quadratic cost F - F* = dx^T H dx), which bounds the move of every
 *     unknown, and of every linear combination of them, in units of its standard
 *     error (median and largest);
 *   - the move of the rotations and of the translation directions between the two
 *     answers (mean over frames, subsfm_rotation_error_mean /
 *     subsfm_translation_error) as a fraction of the exact answer's own error
 *     against the ground truth (largest over the scenes).
 *   bench_refine_stop [SCENES [ROW]]  (default 30 scenes per configuration; ROW: that
 *                                     row only, 0-based)
 * The default solves go through subsfm_refine_solve and the exact ones through
 * subsfm_refine_solve_visible (no mask: the same solve), so that
 *   valgrind --tool=callgrind --toggle-collect=subsfm_refine_solve bench_refine_stop 30 0
 * counts the default solves of a row alone (the instructions / SCENES: their mean).
 * Start "sb": the forced small-baseline solve of the motion type (a converged
 * solve); "gt": the ground truth. Run with OPENBLAS_NUM_THREADS=1. */
#define _POSIX_C_SOURCE 200112L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "subsfm.h"
#include "bench_util.h"

typedef struct config {
    int np, nf, planar, from_sb;
    double noise_px;
} config;

static const config CONFIGS[] = {
    { 20, 8, 0, 1, 1.0 },   { 20, 8, 0, 1, 0.3 },  { 20, 8, 0, 1, 3.0 }, { 20, 8, 0, 0, 1.0 },
    { 20, 8, 1, 1, 1.0 },   { 20, 4, 0, 1, 1.0 },  { 100, 8, 0, 1, 1.0 }, { 1000, 8, 0, 1, 1.0 },
    { 1000, 8, 1, 1, 1.0 }, { 100, 30, 0, 1, 1.0 },
};
#define N_CONFIGS (int)(sizeof CONFIGS / sizeof CONFIGS[0])

typedef struct outcome {
    int ok, fired, attempts[2];
    double d, rot_ratio, trans_ratio;
} outcome;

static double median(double *v, int n)
{
    qsort(v, (size_t)n, sizeof *v, cmp_double);
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

static outcome one_scene(const config *c, int seed)
{
    const int nf = c->nf, np = c->np;
    subsfm_sb_scene_options so;
    subsfm_sb_options sbo;
    subsfm_refine_options ro;
    subsfm_refine_report rep[2];
    double *x = malloc(sizeof(double) * 2 * nf * np), *Rt = malloc(sizeof(double) * 9 * nf),
           *Tt = malloc(sizeof(double) * 3 * nf), *Zt = malloc(sizeof(double) * np),
           *R = malloc(sizeof(double) * 9 * nf), *T = malloc(sizeof(double) * 3 * nf),
           *Z = malloc(sizeof(double) * np), *Ro = malloc(sizeof(double) * 18 * nf),
           *To = malloc(sizeof(double) * 6 * nf), *Zo = malloc(sizeof(double) * 2 * np), n[3];
    size_t bytes = 0;
    void *ws;
    outcome o;
    int k;
    memset(&o, 0, sizeof o);
    subsfm_sb_scene_options_init(&so);
    so.np = np;
    so.nf = nf;
    so.motion = c->planar ? SUBSFM_MOTION_PLANAR : SUBSFM_MOTION_GENERAL;
    so.noise_px = c->noise_px;
    so.seed = (uint64_t)(1000 * seed + 17);
    if (subsfm_sb_scene_generate(x, Rt, Tt, Zt, n, NULL, &so) != SUBSFM_OK) goto done;
    memcpy(R, Rt, sizeof(double) * 9 * nf);
    memcpy(T, Tt, sizeof(double) * 3 * nf);
    memcpy(Z, Zt, sizeof(double) * np);
    if (c->from_sb) {
        subsfm_sb_options_init(&sbo);
        sbo.motion = so.motion;
        subsfm_sb_workspace_size(&bytes, nf, np, &sbo);
        ws = aligned(bytes);
        k = subsfm_sb_solve(R, T, Z, NULL, x, nf, np, NULL, &sbo, ws, bytes);
        free(ws);
        if (k < 0) goto done;
    }
    subsfm_refine_options_init(&ro);
    ro.focal_px = 250.0;
    ro.planar = c->planar;
    subsfm_refine_workspace_size(&bytes, nf, np, &ro);
    ws = aligned(bytes);
    for (k = 0; k < 2; ++k) {
        ro.uncertainty_tolerance = k == 0 ? 0.1 : 0.0;
        subsfm_refine_report_init(&rep[k]);
        if ((k == 0 ? subsfm_refine_solve(Ro, To, Zo, NULL, NULL, &rep[0], NULL, x, R, T, Z, NULL,
                                          c->planar ? n : NULL, nf, np, &ro, ws, bytes)
                    : subsfm_refine_solve_visible(Ro + 9 * nf, To + 3 * nf, Zo + np, NULL, NULL, &rep[1], NULL, x,
                                                  NULL, R, T, Z, NULL, c->planar ? n : NULL, nf, np, &ro, ws,
                                                  bytes)) < 0) {
            free(ws);
            goto done;
        }
        o.attempts[k] = rep[k].iterations;
    }
    free(ws);
    {
        double dof = 2.0 * nf * np - (c->planar ? 5.0 * (nf - 1) + 1.0 : 6.0 * (nf - 1) - 1.0) - 3.0 * np;
        double move_r, err_r, move_t, err_t;
        o.d = sqrt(fmax(rep[0].final_cost - rep[1].final_cost, 0.0) / (rep[1].final_cost / dof));
        o.fired = rep[0].termination == SUBSFM_REFINE_STOP_UNCERTAINTY;
        subsfm_rotation_error_mean(&move_r, Ro + 9 * nf, Ro, nf);
        subsfm_rotation_error_mean(&err_r, Rt, Ro + 9 * nf, nf);
        subsfm_translation_error(&move_t, To + 3 * nf, To, nf);
        subsfm_translation_error(&err_t, Tt, To + 3 * nf, nf);
        o.rot_ratio = move_r / err_r;
        o.trans_ratio = move_t / err_t;
        o.ok = 1;
    }
done:
    free(x); free(Rt); free(Tt); free(Zt); free(R); free(T); free(Z); free(Ro); free(To); free(Zo);
    return o;
}

int main(int argc, char **argv)
{
    const int scenes = argc > 1 && atoi(argv[1]) > 0 ? atoi(argv[1]) : 30;
    const int only = argc > 2 ? atoi(argv[2]) : -1;
    double *a0 = malloc(sizeof(double) * scenes), *a1 = malloc(sizeof(double) * scenes),
           *d = malloc(sizeof(double) * scenes);
    int k, s;
    printf("The statistical stop (uncertainty_tolerance 0.1) against the exact minimum (0), %d scenes "
           "per row (subsfm_sb_scene_generate, f = 250 px, tau 0.1-0.2, seeds 1..%d):\n\n", scenes, scenes);
    printf("| points x frames | motion | start | noise px | attempts exact / default (median) | stop fired "
           "| d median | d max | rotation move / error max | translation move / error max |\n");
    printf("|---|---|---|---|---|---|---|---|---|---|\n");
    for (k = 0; k < N_CONFIGS; ++k) {
        const config *c = &CONFIGS[k];
        int n = 0, fired = 0;
        if (only >= 0 && k != only) continue;
        double dmax = 0.0, rmax = 0.0, tmax = 0.0;
        for (s = 1; s <= scenes; ++s) {
            outcome o = one_scene(c, s);
            if (!o.ok) continue;
            a0[n] = o.attempts[1];
            a1[n] = o.attempts[0];
            d[n] = o.d;
            dmax = fmax(dmax, o.d);
            rmax = fmax(rmax, o.rot_ratio);
            tmax = fmax(tmax, o.trans_ratio);
            fired += o.fired;
            ++n;
        }
        if (n == 0) continue;
        printf("| %d x %d | %s | %s | %.1f | %.0f / %.0f | %d of %d | %.3f | %.3f | %.4f | %.4f |\n", c->np, c->nf,
               c->planar ? "planar" : "general", c->from_sb ? "sb" : "gt", c->noise_px, median(a0, n),
               median(a1, n), fired, n, median(d, n), dmax, rmax, tmax);
        fflush(stdout);
    }
    free(a0); free(a1); free(d);
    return 0;
}
