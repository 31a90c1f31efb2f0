/*
 * sb_tracks.c - subsfm_sb_solve_visible (include/subsfm.h): small-baseline
 * SfM of tracks that come and go and may hold gross outliers. Stage 1 solves
 * paper 000's Algorithm 1 on complete tracks (all of them, or the inliers the
 * consensus of sb_robust.c finds); stage 2 minimises the re-projection error
 * over every observed entry of the kept tracks (src/refine).
 */
#include "sb_tracks.h"
#include "sb_internal.h"
#include "sb_select.h"
#include "sb_driver.h"

#include <math.h>
#include <string.h>

/* Huber scale of the robust refinement, in units of the noise estimate. */
#define SB_HUBER_SIGMAS 2.0
/* A start depth of the refinement below this fraction of the mean inverse
 * depth is put there (a far point, as subsfm_sb_solve's floor). */
#define SB_ZETA_FLOOR 1e-3

/* The larger of the plain solve's and the refinement's workspace (both
 * refinement models: the solve decides the motion type). */
static subsfm_status inner_bytes(size_t *need, int nf, int np, const subsfm_sb_options *plain)
{
    subsfm_refine_options ro;
    size_t b = 0;
    int planar;
    subsfm_status st = sf_sb_complete_workspace_size(need, nf, np, plain);
    if (st != SUBSFM_OK) return st;
    subsfm_refine_options_init(&ro);
    for (planar = 0; planar <= 1; ++planar) {
        ro.planar = planar;
        if (subsfm_refine_workspace_size(&b, nf, np, &ro) == SUBSFM_OK && b > *need) *need = b;
    }
    return SUBSFM_OK;
}

static void tracks_layout(sf_arena *a, sb_tracks *t, int nf, int np, size_t inner)
{
    int *ov = &a->overflow;
    const size_t fnp = sf_size_mul((size_t)nf, (size_t)np, ov);
    t->xs = sf_arena_doubles(a, sf_size_mul(fnp, 2, ov));
    t->vis_s = sf_arena_bytes(a, fnp, 1);
    t->Rs = sf_arena_doubles(a, 9 * (size_t)nf);
    t->Ts = sf_arena_doubles(a, 3 * (size_t)nf);
    t->Zs = sf_arena_doubles(a, np);
    t->Rb = sf_arena_doubles(a, 9 * (size_t)nf);
    t->Tb = sf_arena_doubles(a, 3 * (size_t)nf);
    t->Rr = sf_arena_doubles(a, 9 * (size_t)nf);
    t->Tr = sf_arena_doubles(a, 3 * (size_t)nf);
    t->Zr = sf_arena_doubles(a, np);
    t->zeta = sf_arena_doubles(a, np);
    t->fit = sf_arena_doubles(a, np);
    t->worst = sf_arena_doubles(a, np);
    t->dist = sf_arena_doubles(a, fnp);
    t->scratch = sf_arena_doubles(a, fnp);
    t->complete = sf_arena_ints(a, np);
    t->pick = sf_arena_ints(a, np);
    t->counted = sf_arena_bytes(a, np, 1);
    t->inl = sf_arena_bytes(a, np, 1);
    t->keep = sf_arena_bytes(a, np, 1);
    t->inner = sf_arena_bytes(a, inner, 1);
    t->inner_bytes = inner;
}

static subsfm_status measure(size_t *bytes, size_t *inner, int nf, int np, const subsfm_sb_options *plain)
{
    sf_arena a;
    sb_tracks t;
    subsfm_status st = inner_bytes(inner, nf, np, plain);
    if (st != SUBSFM_OK) return st;
    sf_arena_measure(&a);
    tracks_layout(&a, &t, nf, np, *inner);
    *bytes = sf_arena_total(&a);
    return *bytes == SIZE_MAX ? SUBSFM_ERR_SIZE_OVERFLOW : SUBSFM_OK;
}

subsfm_status subsfm_sb_visible_workspace_size(size_t *bytes, int nf, int np, const subsfm_sb_options *opts)
{
    subsfm_sb_options o;
    size_t inner = 0;
    subsfm_status st;
    if (bytes == NULL) return SUBSFM_ERR_NULL_POINTER;
    st = sf_sb_adopt_options(&o, opts);
    if (st != SUBSFM_OK) return st;
    o.robust = 0;
    return measure(bytes, &inner, nf, np, &o);
}

/* The mask rules: entries 0 or 1, frame 0 all 1; counted tracks (frame 0 and
 * another frame), the list of complete ones; observed entries finite. */
static subsfm_status read_mask(sb_tracks *t)
{
    int i, p;
    t->ncomplete = 0;
    for (p = 0; p < t->np; ++p) {
        int seen = 0;
        for (i = 0; i < t->nf; ++i) {
            const double *u = t->x + ((size_t)i * t->np + p) * 2;
            unsigned char v = t->visible == NULL ? 1 : t->visible[(size_t)i * t->np + p];
            if (v > 1 || (i == 0 && v != 1)) return SUBSFM_ERR_BAD_OPTION;
            if (v && !(isfinite(u[0]) && isfinite(u[1]))) return SUBSFM_ERR_NONFINITE;
            if (i > 0) seen += v;
        }
        t->counted[p] = seen > 0;
        if (seen == t->nf - 1) t->complete[t->ncomplete++] = p;
    }
    return t->ncomplete >= SUBSFM_SB_MIN_POINTS ? SUBSFM_OK : SUBSFM_ERR_DEGENERATE;
}

/* Stage 1 without the robust mode: the solve on every complete track. */
static subsfm_status solve_complete(sb_tracks *t, subsfm_sb_report *rep)
{
    subsfm_status st = sf_sbt_solve_subset(t, t->complete, t->ncomplete, t->o, rep);
    if (st != SUBSFM_OK && st != SUBSFM_NOT_CONVERGED) return st;
    sf_sbt_track_fit(t, t->Rs, t->Ts);
    memcpy(t->inl, t->counted, (size_t)t->np);
    return st;
}

/* The kept tracks whose triangulated point lies in front of every camera that
 * observes it, in pick[0..k-1]; their start inverse depths floored. */
static int refinement_tracks(sb_tracks *t, const double *R, const double *T)
{
    double mean = 0.0;
    int p, i, k = 0, n = 0;
    for (p = 0; p < t->np; ++p)
        if (t->inl[p] && t->zeta[p] > 0.0) { mean += t->zeta[p]; ++n; }
    mean = n > 0 ? mean / n : 1.0;
    for (p = 0; p < t->np; ++p) {
        int front = t->inl[p];
        double w;
        if (!front) continue;
        w = t->zeta[p] > SB_ZETA_FLOOR * mean ? t->zeta[p] : SB_ZETA_FLOOR * mean;
        for (i = 1; i < t->nf && front; ++i) {
            const double *Ri = R + 9 * (size_t)i, *Ti = T + 3 * (size_t)i, *x0 = t->x + 2 * (size_t)p;
            double X[3] = {x0[0] / w - Ti[0], x0[1] / w - Ti[1], 1.0 / w - Ti[2]};
            if (t->visible != NULL && !t->visible[(size_t)i * t->np + p]) continue;
            front = Ri[6] * X[0] + Ri[7] * X[1] + Ri[8] * X[2] > 0.0;
        }
        if (!front) continue;
        t->Zs[k] = 1.0 / w;
        t->pick[k++] = p;
    }
    return k;
}

/* Stage 2: the masked refinement over the kept tracks, from the cameras R, T
 * of stage 1. On success Rr, Tr hold the cameras and Zr[p] the depths of the
 * refined tracks (0 for the others); returns the refinement's status. */
static subsfm_status refine_kept(sb_tracks *t, const double *R, const double *T,
                                 const subsfm_sb_report *rep, double sigma, int robust,
                                 double normal_out[3])
{
    subsfm_refine_options ro;
    int k = refinement_tracks(t, R, T), i, j;
    subsfm_status st;
    if (k < SUBSFM_SB_MIN_POINTS) return SUBSFM_ERR_DEGENERATE;
    for (i = 0; i < t->nf; ++i)
        for (j = 0; j < k; ++j) {
            const size_t src = (size_t)i * t->np + t->pick[j], dst = (size_t)i * k + j;
            unsigned char v = t->visible == NULL ? 1 : t->visible[src];
            t->vis_s[dst] = v;
            t->xs[2 * dst] = v ? t->x[2 * src] : 0.0;
            t->xs[2 * dst + 1] = v ? t->x[2 * src + 1] : 0.0;
        }
    subsfm_refine_options_init(&ro);
    ro.planar = rep->motion == SUBSFM_MOTION_PLANAR;
    if (robust) {
        ro.loss = SUBSFM_LOSS_HUBER;
        ro.loss_scale_px = SB_HUBER_SIGMAS * sigma;
    }
    st = subsfm_refine_solve_visible(t->Rr, t->Tr, t->scratch, NULL, normal_out, NULL, NULL,
                                     t->xs, t->vis_s, R, T, t->Zs, NULL,
                                     ro.planar ? rep->normal : NULL, t->nf, k, &ro, t->inner,
                                     t->inner_bytes);
    if (st != SUBSFM_OK && st != SUBSFM_NOT_CONVERGED) return st;
    for (j = 0; j < t->np; ++j) t->Zr[j] = 0.0;
    for (j = 0; j < k; ++j) t->Zr[t->pick[j]] = t->scratch[j];
    return st;
}

/* RMS distance over the observed moving entries of the inliers, for depths Z. */
static double inlier_rms(const sb_tracks *t, const double *R, const double *T, const double *Z)
{
    double sum = 0.0;
    size_t n = 0;
    int i, p;
    for (p = 0; p < t->np; ++p) {
        const double *x0 = t->x + 2 * (size_t)p;
        if (!t->inl[p] || !(Z[p] > 0.0)) continue;
        for (i = 1; i < t->nf; ++i) {
            const double *Ri = R + 9 * (size_t)i, *Ti = T + 3 * (size_t)i;
            const double *u = t->x + ((size_t)i * t->np + p) * 2;
            double X[3] = {Z[p] * x0[0] - Ti[0], Z[p] * x0[1] - Ti[1], Z[p] - Ti[2]}, c[3];
            int r;
            if (t->visible != NULL && !t->visible[(size_t)i * t->np + p]) continue;
            for (r = 0; r < 3; ++r) c[r] = Ri[3 * r] * X[0] + Ri[3 * r + 1] * X[1] + Ri[3 * r + 2] * X[2];
            sum += (c[0] / c[2] - u[0]) * (c[0] / c[2] - u[0]) + (c[1] / c[2] - u[1]) * (c[1] / c[2] - u[1]);
            ++n;
        }
    }
    return n > 0 ? sqrt(sum / n) : 0.0;
}

/* Outputs with mean(Z) = 1 over the inliers; the others from their
 * triangulation (0 when not in front). */
static void write_outputs(double *R, double *T, double *Z, unsigned char *inliers, sb_tracks *t,
                          const double *Rf, const double *Tf, const double *Zf)
{
    double mean = 0.0;
    int p, n = 0, i;
    for (p = 0; p < t->np; ++p) {
        double z = t->inl[p] && Zf[p] > 0.0 ? Zf[p] : (t->zeta[p] > 0.0 ? 1.0 / t->zeta[p] : 0.0);
        t->scratch[p] = z;
        if (t->inl[p] && z > 0.0) { mean += z; ++n; }
    }
    mean = n > 0 ? mean / n : 1.0;
    memcpy(R, Rf, sizeof(double) * 9 * (size_t)t->nf);
    for (i = 0; i < 3 * t->nf; ++i) T[i] = Tf[i] / mean;
    for (p = 0; p < t->np; ++p) Z[p] = t->scratch[p] / mean;
    if (inliers != NULL) memcpy(inliers, t->inl, (size_t)t->np);
}

/* ROTATION_ONLY from stage 1: its rotations, T = 0, Z = 1, every counted track kept. */
static void rotation_only(double *R, double *T, double *Z, unsigned char *inliers, sb_tracks *t)
{
    int p;
    memcpy(R, t->Rs, sizeof(double) * 9 * (size_t)t->nf);
    memset(T, 0, sizeof(double) * 3 * (size_t)t->nf);
    for (p = 0; p < t->np; ++p) Z[p] = 1.0;
    if (inliers != NULL) memcpy(inliers, t->counted, (size_t)t->np);
}

static int count_ones(const unsigned char *v, int n)
{
    int c = 0, p;
    for (p = 0; p < n; ++p) c += v[p];
    return c;
}

subsfm_status subsfm_sb_solve_visible(double *R, double *T, double *Z, unsigned char *inliers,
                                      subsfm_sb_report *report, const double *x,
                                      const unsigned char *visible, int nf, int np,
                                      const double *R_init, const subsfm_sb_options *opts,
                                      void *workspace, size_t workspace_size)
{
    subsfm_sb_options o, plain;
    subsfm_sb_report rep;
    sb_tracks t;
    sf_arena arena;
    size_t needed = 0, inner = 0;
    subsfm_status st, st1;
    double sigma = 0.0, normal[3] = {0.0, 0.0, 0.0};
    int hypotheses = 0, p;
    const double *Rf, *Tf, *Zf;

    if (R == NULL || T == NULL || Z == NULL || x == NULL) return SUBSFM_ERR_NULL_POINTER;
    st = sf_sb_adopt_options(&o, opts);
    if (st != SUBSFM_OK) return st;
    if (report != NULL && (st = sf_sb_check_report_size(report)) != SUBSFM_OK) return st;
    plain = o;
    plain.robust = 0;
    if (o.robust != 0 && o.robust != 1) return SUBSFM_ERR_BAD_OPTION;
    st = measure(&needed, &inner, nf, np, &plain);
    if (st != SUBSFM_OK) return st;
    (void)R_init; /* the subsets are solved from their own rotations */
    st = sf_workspace_check(workspace, workspace_size, needed);
    if (st != SUBSFM_OK) return st;
    sf_arena_init(&arena, workspace, workspace_size);
    tracks_layout(&arena, &t, nf, np, inner);
    if (arena.exhausted || arena.overflow) return SUBSFM_ERR_INTERNAL;
    t.x = x;
    t.visible = visible;
    t.nf = nf;
    t.np = np;
    t.o = &plain;
    t.o_subset = plain;
    if (t.o_subset.max_iterations > SB_SUBSET_ITERATIONS) t.o_subset.max_iterations = SB_SUBSET_ITERATIONS;
    t.o_subset.planar_restarts = 0;
    t.o_subset.select = 0;
    t.o_local = plain;
    t.o_local.select = 0;
    st = read_mask(&t);
    if (st != SUBSFM_OK) return st;

    subsfm_sb_report_init(&rep);
    st1 = o.robust ? sf_sbt_robust(&t, &rep, &hypotheses, &sigma) : solve_complete(&t, &rep);
    if (st1 == SUBSFM_ROTATION_ONLY) {
        rotation_only(R, T, Z, inliers, &t);
        rep.inliers = count_ones(t.counted, np);
        sf_sb_write_report(report, &rep);
        return st1;
    }
    if (st1 != SUBSFM_OK && st1 != SUBSFM_NOT_CONVERGED) return st1;

    /* Stage 2: refinement from the stage-1 cameras; on failure the stage-1 answer. */
    st = refine_kept(&t, t.Rs, t.Ts, &rep, sigma, o.robust, normal);
    if (st == SUBSFM_OK || st == SUBSFM_NOT_CONVERGED) {
        Rf = t.Rr;
        Tf = t.Tr;
        Zf = t.Zr;
        if (rep.motion == SUBSFM_MOTION_PLANAR) memcpy(rep.normal, normal, sizeof normal);
    } else {
        Rf = t.Rs;
        Tf = t.Ts;
        for (p = 0; p < np; ++p) t.Zr[p] = t.zeta[p] > 0.0 ? 1.0 / t.zeta[p] : 0.0;
        Zf = t.Zr;
    }
    sf_sbt_track_fit(&t, Rf, Tf);
    if (o.robust) sf_sbt_classify(&t, NULL, &sigma);
    write_outputs(R, T, Z, inliers, &t, Rf, Tf, Zf);
    rep.residual = inlier_rms(&t, R, T, Z);
    rep.inliers = count_ones(t.inl, np);
    rep.hypotheses = hypotheses;
    sf_sb_write_report(report, &rep);
    return st1;
}
