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
    t->prefix = sf_arena_ints(a, np);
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
    if (o.robust < SUBSFM_SB_ROBUST_OFF || o.robust > SUBSFM_SB_ROBUST_AUTO) return SUBSFM_ERR_BAD_OPTION;
    o.robust = SUBSFM_SB_ROBUST_OFF;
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

static int observed_entry(const sb_tracks *t, int i, int p)
{
    return t->visible == NULL || t->visible[(size_t)i * t->np + p];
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

/* The refinement's tracks: the inliers and the outlier tracks' consistent
 * prefixes (sf_sbt_salvage_prefixes); its entries: their observed ones, of a
 * salvaged track those of frames 0..prefix[p]. */
static int refined_track(const sb_tracks *t, int p) { return t->inl[p] || t->prefix[p] > 0; }
static int refined_entry(const sb_tracks *t, int i, int p)
{
    return observed_entry(t, i, p) && (t->inl[p] || i <= t->prefix[p]);
}

/* The refined tracks whose triangulated point lies in front of every camera
 * that observes it, in pick[0..k-1]; their start inverse depths floored. */
static int refinement_tracks(sb_tracks *t, const double *R, const double *T)
{
    double mean = 0.0;
    int p, i, k = 0, n = 0;
    for (p = 0; p < t->np; ++p)
        if (t->inl[p] && t->zeta[p] > 0.0) { mean += t->zeta[p]; ++n; }
    mean = n > 0 ? mean / n : 1.0;
    for (p = 0; p < t->np; ++p) {
        int front = refined_track(t, p);
        double w;
        if (!front) continue;
        w = t->zeta[p] > SB_ZETA_FLOOR * mean ? t->zeta[p] : SB_ZETA_FLOOR * mean;
        for (i = 1; i < t->nf && front; ++i) {
            const double *Ri = R + 9 * (size_t)i, *Ti = T + 3 * (size_t)i, *x0 = t->x + 2 * (size_t)p;
            double X[3] = {x0[0] / w - Ti[0], x0[1] / w - Ti[1], 1.0 / w - Ti[2]};
            if (!refined_entry(t, i, p)) continue;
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
            unsigned char v = (unsigned char)refined_entry(t, i, t->pick[j]);
            t->vis_s[dst] = v;
            t->xs[2 * dst] = v ? t->x[2 * src] : 0.0;
            t->xs[2 * dst + 1] = v ? t->x[2 * src + 1] : 0.0;
        }
    subsfm_refine_options_init(&ro);
    ro.planar = rep->answer_motion == SUBSFM_MOTION_PLANAR;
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
        double z = refined_track(t, p) && Zf[p] > 0.0 ? Zf[p] : (t->zeta[p] > 0.0 ? 1.0 / t->zeta[p] : 0.0);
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

static int usable(subsfm_status st) { return st == SUBSFM_OK || st == SUBSFM_NOT_CONVERGED; }

/* Auto mode with a mask: the outlier test on the fit of every counted track
 * to the cameras R, T (sum of squared distances over its observed moving
 * frames). The test's null distribution (chi^2 of the track's coordinates at
 * the median scale) holds for residuals at cameras fitted to the track: R, T
 * are the two-stage answer over every counted track, never the stage-1
 * cameras of the complete tracks alone, at which an incomplete track's
 * residuals also carry the cameras' error with respect to its frames. */
static int answer_suspect_masked(sb_tracks *t, const double *R, const double *T)
{
    int p, i;
    sf_sbt_track_fit(t, R, T);
    for (p = 0; p < t->np; ++p) {
        int k = 0;
        for (i = 1; i < t->nf && t->counted[p]; ++i) k += observed_entry(t, i, p);
        t->pick[p] = k;
    }
    sf_sbt_misfits(t->Zs, t->x, t->visible, t->nf, t->np, R, T, t->zeta);
    return sf_sbt_outliers_suspected(t->Zs, t->pick, t->np, t->nf, t->scratch);
}

static int count_ones(const unsigned char *v, int n)
{
    int c = 0, p;
    for (p = 0; p < n; ++p) c += v[p];
    return c;
}

/* 1 when the robust stage kept every counted track. */
static int none_rejected(const sb_tracks *t)
{
    return count_ones(t->inl, t->np) == count_ones(t->counted, t->np);
}

/* The robust stage (sb_robust.c) on the tracks; its answer (inl, Rs, Ts,
 * *rep with SUBSFM_SB_STAGE_OUTLIERS, *st) adopted when `always` or when it
 * succeeds and rejects a track: returns 1 then, else 0 with *hypotheses and
 * *sigma cleared and *rep, *st untouched. */
static int robust_stage(sb_tracks *t, int always, subsfm_sb_report *rep, subsfm_status *st, int *hypotheses,
                        double *sigma)
{
    subsfm_sb_report r;
    subsfm_status sr;
    subsfm_sb_report_init(&r);
    sr = sf_sbt_robust(t, &r, hypotheses, sigma);
    if (always || (usable(sr) && !none_rejected(t))) {
        *rep = r;
        rep->stages |= SUBSFM_SB_STAGE_OUTLIERS;
        *st = sr;
        return 1;
    }
    *hypotheses = 0;
    *sigma = 0.0;
    return 0;
}

/* Stage 1 by the robust mode: OFF the plain solve on the complete tracks;
 * ALWAYS the robust stage; SB_ROBUST_CONFIRM and SB_ROBUST_CONSEQUENCE (the
 * auto mode without a mask, whose test fired on the default answer) the
 * robust stage, and when it fails or rejects no track *keep_default (the
 * caller has the answer). AUTO
 * with a mask is OFF here: its test judges the two-stage answer
 * (solve_tracks). *ran: 1 when the robust stage's answer is the one kept. */
static subsfm_status stage1(sb_tracks *t, int robust, subsfm_sb_report *rep, int *hypotheses,
                            double *sigma, int *ran, int *keep_default)
{
    subsfm_status st = SUBSFM_OK;
    *ran = *keep_default = 0;
    if (robust == SUBSFM_SB_ROBUST_OFF) return solve_complete(t, rep);
    *ran = robust_stage(t, robust == SUBSFM_SB_ROBUST_ALWAYS, rep, &st, hypotheses, sigma);
    *keep_default = !*ran;
    return st;
}

/* Stage 2: the refinement from the stage-1 cameras Rs, Ts (with the outlier
 * tracks' consistent prefixes after the robust stage) into Rr, Tr, Zr; when
 * it fails, the stage-1 answer copied there. */
static void stage2(sb_tracks *t, subsfm_sb_report *rep, double sigma, int ran)
{
    double normal[3] = {0.0, 0.0, 0.0};
    int p;
    if (ran) sf_sbt_salvage_prefixes(t, t->Rs, t->Ts, sigma);
    if (usable(refine_kept(t, t->Rs, t->Ts, rep, sigma, ran, normal))) {
        if (rep->answer_motion == SUBSFM_MOTION_PLANAR) memcpy(rep->normal, normal, sizeof normal);
        return;
    }
    memcpy(t->Rr, t->Rs, sizeof(double) * 9 * (size_t)t->nf);
    memcpy(t->Tr, t->Ts, sizeof(double) * 3 * (size_t)t->nf);
    for (p = 0; p < t->np; ++p) t->Zr[p] = t->zeta[p] > 0.0 ? 1.0 / t->zeta[p] : 0.0;
}

/* Auto mode with a mask, past stage 2 (the two-stage answer in Rr, Tr, Zr):
 * the outlier test on that answer; when it fires, the two-stage answer is
 * written to R, T, Z and the robust stage runs, whose answer replaces it only
 * when it rejects a track and moves the inliers' fit beyond their noise
 * (sf_sbt_robust_answer_moves: the rule without a mask, each track over its
 * observed frames). Returns 1: the robust answer (Rr, Tr, Zr, inl; *rep,
 * *st its own) is to be written; 0: the two-stage answer (inl the counted
 * tracks); 2: the two-stage answer stays in R, T, Z and inl marks the
 * suspects (*rep the two-stage report with SUBSFM_SB_STAGE_SUSPECTS). */
static int auto_masked(sb_tracks *t, double *R, double *T, double *Z, subsfm_sb_report *rep, subsfm_status *st,
                       int *hypotheses, double *sigma)
{
    subsfm_sb_report robust_rep = *rep;
    subsfm_status sr = *st;
    double residual;
    if (!answer_suspect_masked(t, t->Rr, t->Tr)) return 0;
    memcpy(t->inl, t->counted, (size_t)t->np);
    sf_sbt_track_fit(t, t->Rr, t->Tr);
    write_outputs(R, T, Z, NULL, t, t->Rr, t->Tr, t->Zr);
    residual = inlier_rms(t, R, T, Z);
    if (!robust_stage(t, 0, &robust_rep, &sr, hypotheses, sigma)) {
        memcpy(t->inl, t->counted, (size_t)t->np);
        return 0;
    }
    stage2(t, &robust_rep, *sigma, 1);
    sf_sbt_track_fit(t, t->Rr, t->Tr);
    sf_sbt_classify(t, NULL, sigma);
    if (sf_sbt_robust_answer_moves(t->x, t->visible, t->nf, t->np, t->inl, R, T, Z, t->Rr, t->Tr, t->Zr)) {
        *rep = robust_rep;
        *st = sr;
        return 1;
    }
    rep->residual = residual;
    rep->stages |= SUBSFM_SB_STAGE_SUSPECTS;
    return 2;
}

/* subsfm_sb_solve_visible past the argument checks of the public entry
 * points (o adopted and checked). AUTO (with a mask): the two-stage answer
 * over every counted track, the outlier test on it, and only when a track
 * fails the test the robust stage (auto_masked); when stage 1 finds no
 * translation (ROTATION_ONLY), the robust stage, whose answer is returned
 * when it rejects a track (as a failed default solve without a mask). */
static subsfm_status solve_tracks(double *R, double *T, double *Z, unsigned char *inliers,
                                  subsfm_sb_report *report, const double *x, const unsigned char *visible,
                                  int nf, int np, const subsfm_sb_options *o, void *workspace,
                                  size_t workspace_size, int *keep_default)
{
    subsfm_sb_options plain;
    subsfm_sb_report rep;
    sb_tracks t;
    sf_arena arena;
    size_t needed = 0, inner = 0;
    subsfm_status st, st1;
    double sigma = 0.0;
    int hypotheses = 0, ran = 0, automatic = o->robust == SUBSFM_SB_ROBUST_AUTO;

    plain = *o;
    plain.robust = SUBSFM_SB_ROBUST_OFF;
    st = measure(&needed, &inner, nf, np, &plain);
    if (st != SUBSFM_OK) return st;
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
    memset(t.prefix, 0, sizeof(int) * (size_t)np);

    subsfm_sb_report_init(&rep);
    st1 = stage1(&t, automatic ? SUBSFM_SB_ROBUST_OFF : o->robust, &rep, &hypotheses, &sigma, &ran,
                 keep_default);
    if (*keep_default) return st1; /* nothing written */
    if (st1 == SUBSFM_ROTATION_ONLY && automatic) { /* a gross track can hide the translation */
        memcpy(t.Rr, t.Rs, sizeof(double) * 9 * (size_t)nf);
        ran = robust_stage(&t, 0, &rep, &st1, &hypotheses, &sigma);
        if (!ran) memcpy(t.Rs, t.Rr, sizeof(double) * 9 * (size_t)nf);
    }
    if (st1 == SUBSFM_ROTATION_ONLY) {
        rotation_only(R, T, Z, inliers, &t);
        rep.inliers = count_ones(t.counted, np);
        sf_sb_write_report(report, &rep);
        return st1;
    }
    if (!usable(st1)) return st1;
    stage2(&t, &rep, sigma, ran);
    if (automatic && !ran) {
        int kept = auto_masked(&t, R, T, Z, &rep, &st1, &hypotheses, &sigma);
        if (kept == 2) { /* the two-stage answer (written); the mask marks the suspects */
            if (inliers != NULL) memcpy(inliers, t.inl, (size_t)np);
            rep.inliers = count_ones(t.inl, np);
            rep.hypotheses = hypotheses;
            sf_sb_write_report(report, &rep);
            return st1;
        }
        ran = kept;
    }
    sf_sbt_track_fit(&t, t.Rr, t.Tr);
    if (ran) sf_sbt_classify(&t, NULL, &sigma);
    if (ran && o->robust == SB_ROBUST_CONSEQUENCE &&
        !sf_sbt_robust_answer_moves(x, NULL, nf, np, t.inl, R, T, Z, t.Rr, t.Tr, t.Zr)) {
        /* the default answer in R, T, Z stays; the mask marks the suspects */
        if (inliers != NULL) memcpy(inliers, t.inl, (size_t)np);
        rep.inliers = count_ones(t.inl, np);
        rep.hypotheses = hypotheses;
        sf_sb_write_report(report, &rep);
        *keep_default = 2;
        return st1;
    }
    write_outputs(R, T, Z, inliers, &t, t.Rr, t.Tr, t.Zr);
    rep.residual = inlier_rms(&t, R, T, Z);
    rep.inliers = count_ones(t.inl, np);
    rep.hypotheses = hypotheses;
    sf_sb_write_report(report, &rep);
    return st1;
}

/* The outlier test on the default solve's answer, in the workspace the solve
 * has left (3 np + nf doubles: far less than it used). */
static int answer_suspect(const double *x, int nf, int np, const double *R, const double *T, const double *Z,
                          void *workspace, size_t workspace_size)
{
    sf_arena arena;
    double *ss, *zeta, *scratch;
    int p;
    sf_arena_init(&arena, workspace, workspace_size);
    ss = sf_arena_doubles(&arena, np);
    zeta = sf_arena_doubles(&arena, np);
    scratch = sf_arena_doubles(&arena, (size_t)np + nf);
    if (arena.exhausted || arena.overflow) return 1; /* cannot happen: the robust stage decides */
    for (p = 0; p < np; ++p) zeta[p] = 1.0 / Z[p];
    sf_sbt_misfits(ss, x, NULL, nf, np, R, T, zeta);
    return sf_sbt_outliers_suspected(ss, NULL, np, nf, scratch);
}

/* The default solve's failures a gross outlier track can cause on valid input
 * (a track that fits no positive depth, an iteration it sends astray): the
 * auto mode then tries the robust stage. The input checks' failures (a
 * coordinate beyond 1e4 is POINT_AT_INFINITY too) stay failures. */
static int outlier_failure(subsfm_status st, const double *x, int nf, int np, void *workspace,
                           size_t workspace_size)
{
    sf_arena arena;
    int *order;
    if (st != SUBSFM_ERR_POINT_AT_INFINITY && st != SUBSFM_ERR_NO_CONVERGENCE) return 0;
    sf_arena_init(&arena, workspace, workspace_size);
    order = sf_arena_ints(&arena, np);
    if (arena.exhausted || arena.overflow) return 0;
    return sf_sb_check_input(x, nf, np, NULL, order) == SUBSFM_OK;
}

subsfm_status sf_sbt_solve_auto(double *R, double *T, double *Z, unsigned char *inliers,
                                subsfm_sb_report *report, const double *x, int nf, int np,
                                const double *R_init, const subsfm_sb_options *o, void *workspace,
                                size_t workspace_size)
{
    subsfm_sb_options plain = *o, confirm = *o;
    subsfm_sb_report rep;
    size_t needed = 0, inner = 0;
    subsfm_status st;
    int testable;
    plain.robust = SUBSFM_SB_ROBUST_OFF;
    if (report != NULL && (st = sf_sb_check_report_size(report)) != SUBSFM_OK) return st;
    if ((st = sf_sb_check_options(o)) != SUBSFM_OK) return st;
    /* the test needs the default solve's refined answer; elsewhere AUTO is OFF */
    testable = sf_sb_pipeline_applies_to(o, np);
    st = testable ? measure(&needed, &inner, nf, np, &plain)
                  : sf_sb_complete_workspace_size(&needed, nf, np, &plain);
    if (st != SUBSFM_OK) return st;
    st = sf_workspace_check(workspace, workspace_size, needed);
    if (st != SUBSFM_OK) return st;
    subsfm_sb_report_init(&rep);
    st = sf_sb_solve_complete(R, T, Z, &rep, x, nf, np, R_init, &plain, workspace, workspace_size);
    if (st < 0 && !(testable && outlier_failure(st, x, nf, np, workspace, workspace_size))) return st;
    if (testable && (st < 0 || answer_suspect(x, nf, np, R, T, Z, workspace, workspace_size))) {
        subsfm_sb_report rr;
        subsfm_status sr;
        int keep_default = 0;
        /* a default answer in R, T, Z: the robust answer must earn its place
         * (sb_robust_keep.c); none: the robust answer if it has one */
        confirm.robust = st < 0 ? SB_ROBUST_CONFIRM : SB_ROBUST_CONSEQUENCE;
        subsfm_sb_report_init(&rr);
        sr = solve_tracks(R, T, Z, inliers, &rr, x, NULL, nf, np, &confirm, workspace, workspace_size,
                          &keep_default);
        if (!keep_default && (usable(sr) || sr == SUBSFM_ROTATION_ONLY)) { /* R, T, Z written */
            sf_sb_write_report(report, &rr);
            return sr;
        }
        if (keep_default == 2) { /* the default answer; the mask (written) marks the suspects */
            rep.stages |= SUBSFM_SB_STAGE_SUSPECTS;
            rep.inliers = rr.inliers;
            rep.hypotheses = rr.hypotheses;
            sf_sb_write_report(report, &rep);
            return st;
        }
    }
    /* no suspect, or the robust stage failed or rejected no track (R, T, Z
     * untouched): the default answer */
    if (st < 0) return st;
    if (inliers != NULL) memset(inliers, 1, (size_t)np);
    sf_sb_write_report(report, &rep);
    return st;
}

subsfm_status subsfm_sb_solve_visible(double *R, double *T, double *Z, unsigned char *inliers,
                                      subsfm_sb_report *report, const double *x,
                                      const unsigned char *visible, int nf, int np,
                                      const double *R_init, const subsfm_sb_options *opts,
                                      void *workspace, size_t workspace_size)
{
    subsfm_sb_options o;
    subsfm_status st;
    if (R == NULL || T == NULL || Z == NULL || x == NULL) return SUBSFM_ERR_NULL_POINTER;
    st = sf_sb_adopt_options(&o, opts);
    if (st != SUBSFM_OK) return st;
    if (report != NULL && (st = sf_sb_check_report_size(report)) != SUBSFM_OK) return st;
    if (o.robust < SUBSFM_SB_ROBUST_OFF || o.robust > SUBSFM_SB_ROBUST_AUTO) return SUBSFM_ERR_BAD_OPTION;
    if (o.robust == SUBSFM_SB_ROBUST_AUTO && visible == NULL) /* subsfm_sb_solve's answer, tested */
        return sf_sbt_solve_auto(R, T, Z, inliers, report, x, nf, np, R_init, &o, workspace, workspace_size);
    if (o.robust == SUBSFM_SB_ROBUST_AUTO && !sf_sb_pipeline_applies_to(&o, np))
        o.robust = SUBSFM_SB_ROBUST_OFF; /* the test needs the default solve's refined answer */
    if (R_init != NULL) /* the subsets and the complete tracks are solved from their own rotations */
        return SUBSFM_ERR_BAD_OPTION;
    {
        int keep_default = 0; /* only SB_ROBUST_CONFIRM sets it */
        return solve_tracks(R, T, Z, inliers, report, x, visible, nf, np, &o, workspace, workspace_size,
                            &keep_default);
    }
}
