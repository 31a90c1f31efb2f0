/* bits_compare.c - the bit-identity witness of a refactoring (issue 10).
 *
 * Runs a fixed set of scenes through the public API of the library it is
 * linked with and prints one line per solve:
 *     <kind> <id> <status> <hash> <residual>
 * hash: FNV-1a (64 bit) of the status, every output array and every report
 * field, bit for bit (outputs start as a fixed NaN pattern, so an output left
 * untouched hashes the same too). bench/bits_compare.sh builds this file
 * against two commits and compares the lines.
 *
 * Scenes (all deterministic, seeds fixed):
 *   sb    the small-baseline generator for general, planar and linear motion,
 *         noise 0 and 1 px, nf 3..8, np 9..300, solved with method AUTO
 *         (motion AUTO and forced), every method of the scene's motion type,
 *         and option variants (refit_steps 0 and 3, no whitening, no
 *         correction, a known noise_sigma, R_init, a known normal, other
 *         multiple-b counts); the dense planar methods only for np <= 100;
 *   ref   the calibrated refinement started from the sb solutions (np <= 40;
 *         planar option on planar scenes);
 *   proj  the projective batch solver (primal, dual, three depth kinds,
 *         acceleration on / off), the stream, and the projective refinement.
 * Usage: bits_compare [quick]   (quick: every seventh configuration)
 * Only the API of 0.x as it stood before issue 10 is used, so the same file
 * builds against the baseline commit. */
#define _POSIX_C_SOURCE 200112L
#include "subsfm.h"
#include "bench_util.h"
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

typedef struct hash { uint64_t h; } hash;

static void hash_bytes(hash *s, const void *p, size_t n)
{
    const unsigned char *b = (const unsigned char *)p;
    size_t i;
    for (i = 0; i < n; ++i) { s->h ^= b[i]; s->h *= UINT64_C(0x100000001b3); }
}
static void hash_doubles(hash *s, const double *v, size_t n) { hash_bytes(s, v, n * sizeof *v); }
static void hash_int(hash *s, int v) { hash_bytes(s, &v, sizeof v); }

static void fill_nan(double *v, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) v[i] = -nan("");
}

static void *workspace(size_t bytes)
{
    static void *buf = NULL;
    static size_t have = 0;
    if (bytes > have) {
        free(buf);
        buf = aligned(bytes);
        have = buf ? bytes : 0;
    }
    return buf;
}

/* ---- small baseline ------------------------------------------------------ */

typedef struct sb_scene {
    int nf, np, motion;
    double noise_px;
    double *x, *R, *T, *Z, normal[3];
} sb_scene;

enum { NVARIANT = 9 };

/* Options variant v of a solve (0: the defaults). */
static void variant_options(subsfm_sb_options *o, int v, const sb_scene *sc, const double **R_init)
{
    *R_init = NULL;
    switch (v) {
    case 1: o->refit_steps = 0; break;
    case 2: o->refit_steps = 3; break;
    case 3: o->whiten = 0; break;
    case 4: o->correct_approximation = 0; break;
    case 5: o->noise_sigma = sc->noise_px > 0.0 ? sc->noise_px / 250.0 : 1e-6; break;
    case 6: *R_init = sc->R; break;
    case 7:
        if (sc->motion == SUBSFM_MOTION_PLANAR) {
            o->use_known_normal = 1;
            memcpy(o->known_normal, sc->normal, sizeof o->known_normal);
        } else {
            o->max_iterations = 7;
        }
        break;
    case 8: o->multiple_b_count = 5; o->multiple_b_alpha_deg = 20.0; o->seed = 11; o->planar_restarts = 2; break;
    default: break;
    }
}

static int run_sb(sb_scene *sc, int method, int motion_opt, int variant, const char *tag, long id,
                  double *R, double *T, double *Z)
{
    subsfm_sb_options o;
    subsfm_sb_report rep;
    const double *R_init;
    size_t bytes = 0;
    hash h = { UINT64_C(0xcbf29ce484222325) };
    subsfm_status st;
    subsfm_sb_options_init(&o);
    o.method = method;
    o.motion = motion_opt;
    variant_options(&o, variant, sc, &R_init);
    subsfm_sb_report_init(&rep);
    fill_nan(R, 9 * (size_t)sc->nf);
    fill_nan(T, 3 * (size_t)sc->nf);
    fill_nan(Z, (size_t)sc->np);
    st = subsfm_sb_workspace_size(&bytes, sc->nf, sc->np, &o);
    if (st == SUBSFM_OK)
        st = subsfm_sb_solve(R, T, Z, &rep, sc->x, sc->nf, sc->np, R_init, &o, workspace(bytes), bytes);
    hash_int(&h, st);
    hash_doubles(&h, R, 9 * (size_t)sc->nf);
    hash_doubles(&h, T, 3 * (size_t)sc->nf);
    hash_doubles(&h, Z, (size_t)sc->np);
    hash_int(&h, rep.motion);
    hash_int(&h, rep.method);
    hash_int(&h, rep.iterations);
    hash_int(&h, rep.converged);
    hash_doubles(&h, rep.singular_values, 3);
    hash_doubles(&h, &rep.residual, 1);
    hash_doubles(&h, rep.normal, 3);
    hash_doubles(&h, &rep.noise_level, 1);
    hash_int(&h, rep.far_points);
    printf("%s %ld m%d o%d v%d %d %016llx %.17g\n", tag, id, method, motion_opt, variant, (int)st,
           (unsigned long long)h.h, rep.residual);
    return st;
}

static void run_refine(const sb_scene *sc, const double *R, const double *T, const double *Z, long id)
{
    subsfm_refine_options o;
    subsfm_refine_report rep;
    size_t bytes = 0;
    const size_t nf = (size_t)sc->nf, np = (size_t)sc->np;
    double Ro[9 * 8], To[3 * 8], Zo[300], Xo[900], no[3], hist[101];
    hash h = { UINT64_C(0xcbf29ce484222325) };
    subsfm_status st;
    subsfm_refine_options_init(&o);
    o.planar = sc->motion == SUBSFM_MOTION_PLANAR;
    o.loss = (int)(id % 3);
    subsfm_refine_report_init(&rep);
    fill_nan(Ro, 9 * nf);
    fill_nan(To, 3 * nf);
    fill_nan(Zo, np);
    fill_nan(Xo, 3 * np);
    fill_nan(no, 3);
    fill_nan(hist, 101);
    st = subsfm_refine_workspace_size(&bytes, sc->nf, sc->np, &o);
    if (st == SUBSFM_OK)
        st = subsfm_refine_solve(Ro, To, Zo, Xo, o.planar ? no : NULL, &rep, hist, sc->x, R, T, Z, NULL,
                                 NULL, sc->nf, sc->np, &o, workspace(bytes), bytes);
    hash_int(&h, st);
    hash_doubles(&h, Ro, 9 * nf);
    hash_doubles(&h, To, 3 * nf);
    hash_doubles(&h, Zo, np);
    hash_doubles(&h, Xo, 3 * np);
    hash_doubles(&h, no, 3);
    hash_doubles(&h, hist, 101);
    hash_doubles(&h, &rep.initial_cost, 1);
    hash_doubles(&h, &rep.final_cost, 1);
    hash_int(&h, rep.iterations);
    hash_int(&h, rep.accepted);
    hash_int(&h, rep.termination);
    printf("ref %ld %d %016llx %.17g\n", id, (int)st, (unsigned long long)h.h, rep.final_cost);
}

/* The methods a forced solve of this motion type may use. */
static int methods_of(int motion, int *m)
{
    int k = 0;
    m[k++] = SUBSFM_SB_METHOD_LINEAR_MOTION;
    if (motion == SUBSFM_MOTION_GENERAL) m[k++] = SUBSFM_SB_METHOD_GENERAL;
    if (motion == SUBSFM_MOTION_LINEAR) m[k++] = SUBSFM_SB_METHOD_LINEAR;
    if (motion == SUBSFM_MOTION_PLANAR) {
        m[k++] = SUBSFM_SB_METHOD_SINGLE_B;
        m[k++] = SUBSFM_SB_METHOD_MULTIPLE_B;
        m[k++] = SUBSFM_SB_METHOD_INTERSECTION;
        m[k++] = SUBSFM_SB_METHOD_HYBRID;
    }
    return k;
}

static long run_smallbase(int quick)
{
    static const int nps[] = { 9, 12, 20, 40, 100, 300 };
    static const int motions[] = { SUBSFM_MOTION_GENERAL, SUBSFM_MOTION_PLANAR, SUBSFM_MOTION_LINEAR };
    static double x[8 * 300 * 2], Rt[72], Tt[24], Zt[300], R[72], T[24], Z[300];
    long id = 0, solves = 0;
    int mi, noise, nf, ki, seed;
    for (mi = 0; mi < 3; ++mi)
        for (noise = 0; noise < 2; ++noise)
            for (nf = 3; nf <= 8; ++nf)
                for (ki = 0; ki < 6; ++ki)
                    for (seed = 0; seed < 3; ++seed, ++id) {
                        subsfm_sb_scene_options so;
                        sb_scene sc;
                        int methods[8], nm, j, st, variant;
                        if (quick && id % 7 != 0) continue;
                        subsfm_sb_scene_options_init(&so);
                        so.np = nps[ki];
                        so.nf = nf;
                        so.motion = motions[mi];
                        so.noise_px = noise ? 1.0 : 0.0;
                        so.tau_min = seed == 2 ? 0.2 : 0.1;
                        so.tau_max = seed == 2 ? 0.4 : 0.2;
                        so.seed = (uint64_t)(1000 * id + 17);
                        sc.nf = nf;
                        sc.np = so.np;
                        sc.motion = so.motion;
                        sc.noise_px = so.noise_px;
                        sc.x = x;
                        sc.R = Rt;
                        sc.T = Tt;
                        sc.Z = Zt;
                        if (subsfm_sb_scene_generate(x, Rt, Tt, Zt, sc.normal, NULL, &so) != SUBSFM_OK) {
                            printf("scene %ld generate-failed\n", id);
                            continue;
                        }
                        variant = (int)(id % NVARIANT);
                        /* AUTO with motion AUTO: the default and one variant */
                        st = run_sb(&sc, SUBSFM_SB_METHOD_AUTO, SUBSFM_MOTION_AUTO, 0, "sb", id, R, T, Z);
                        ++solves;
                        if (so.np <= 40 && (st == SUBSFM_OK || st == SUBSFM_NOT_CONVERGED)) {
                            run_refine(&sc, R, T, Z, id);
                            ++solves;
                        }
                        if (variant != 0) {
                            run_sb(&sc, SUBSFM_SB_METHOD_AUTO, SUBSFM_MOTION_AUTO, variant, "sb", id, R, T, Z);
                            ++solves;
                        }
                        /* AUTO with the motion forced */
                        run_sb(&sc, SUBSFM_SB_METHOD_AUTO, so.motion, variant, "sb", id, R, T, Z);
                        ++solves;
                        /* every method of the motion type */
                        nm = methods_of(so.motion, methods);
                        for (j = 0; j < nm; ++j) {
                            int dense = methods[j] >= SUBSFM_SB_METHOD_SINGLE_B;
                            if (dense && (so.np > 100 || (so.np > 40 && methods[j] == SUBSFM_SB_METHOD_INTERSECTION)))
                                continue;
                            run_sb(&sc, methods[j], SUBSFM_MOTION_AUTO, (variant + j) % NVARIANT, "sb", id, R, T, Z);
                            ++solves;
                        }
                    }
    return solves;
}

/* ---- projective ----------------------------------------------------------- */

static long run_projective(int quick)
{
    static double u[12 * 120 * 2], Pt[12 * 12], Xt[4 * 120], P[12 * 12], X[4 * 120], dep[12 * 120],
        hist[400], P2[12 * 12], X2[4 * 120], rh[101], prox[12], sh[12];
    static const int ns[] = { 10, 20, 40, 120 };
    long id = 0, solves = 0;
    int m, ki, sv, noise, variant;
    for (m = 3; m <= 12; m += 3)
        for (ki = 0; ki < 4; ++ki)
            for (sv = 0; sv < 2; ++sv)
                for (noise = 0; noise < 2; ++noise)
                    for (variant = 0; variant < 6; ++variant, ++id) {
                        subsfm_proj_scene_options so;
                        subsfm_proj_options po;
                        subsfm_proj_info info;
                        const int n = ns[ki];
                        size_t bytes = 0;
                        hash h = { UINT64_C(0xcbf29ce484222325) };
                        subsfm_status st;
                        if (quick && id % 7 != 0) continue;
                        subsfm_proj_scene_options_init(&so);
                        so.n = n;
                        so.m = m;
                        so.slowly_varying = sv;
                        so.noise_px = noise ? 1.0 : 0.0;
                        so.seed = (uint64_t)(77 * id + 5);
                        if (subsfm_proj_scene_generate(u, Pt, Xt, &so) != SUBSFM_OK) {
                            printf("pscene %ld generate-failed\n", id);
                            continue;
                        }
                        subsfm_proj_options_init(&po);
                        po.depths = variant % 3;
                        po.acceleration = variant < 3 ? SUBSFM_PROJ_ACCEL_DEFAULT : (variant == 3 ? 0 : 2);
                        po.dual = variant == 5 && n <= 40;
                        memset(&info, 0, sizeof info);
                        info.struct_size = sizeof info;
                        fill_nan(P, 12 * (size_t)m);
                        fill_nan(X, 4 * (size_t)n);
                        fill_nan(dep, (size_t)m * n);
                        fill_nan(hist, 400);
                        st = subsfm_proj_workspace_size(&bytes, m, n, &po);
                        if (st == SUBSFM_OK)
                            st = subsfm_proj_solve(P, X, dep, hist, &info, u, m, n, &po, workspace(bytes), bytes);
                        hash_int(&h, st);
                        hash_doubles(&h, P, 12 * (size_t)m);
                        hash_doubles(&h, X, 4 * (size_t)n);
                        hash_doubles(&h, dep, (size_t)m * n);
                        hash_doubles(&h, hist, 400);
                        hash_int(&h, info.iterations);
                        hash_int(&h, info.converged);
                        hash_doubles(&h, &info.proximity, 5);
                        printf("proj %ld d%d a%d u%d %d %016llx %.17g\n", id, po.depths, po.acceleration, po.dual,
                               (int)st, (unsigned long long)h.h, info.proximity);
                        ++solves;
                        if ((st == SUBSFM_OK || st == SUBSFM_NOT_CONVERGED) && variant == 0 && n <= 40) {
                            subsfm_refine_options ro;
                            subsfm_refine_report rr;
                            hash g = { UINT64_C(0xcbf29ce484222325) };
                            subsfm_refine_options_init(&ro);
                            ro.loss = (int)(id % 3);
                            subsfm_refine_report_init(&rr);
                            fill_nan(P2, 12 * (size_t)m);
                            fill_nan(X2, 4 * (size_t)n);
                            fill_nan(rh, 101);
                            st = subsfm_refine_projective_workspace_size(&bytes, m, n, &ro);
                            if (st == SUBSFM_OK)
                                st = subsfm_refine_projective_solve(P2, X2, &rr, rh, u, P, X, m, n, &ro,
                                                                    workspace(bytes), bytes);
                            hash_int(&g, st);
                            hash_doubles(&g, P2, 12 * (size_t)m);
                            hash_doubles(&g, X2, 4 * (size_t)n);
                            hash_doubles(&g, rh, 101);
                            hash_doubles(&g, &rr.initial_cost, 2);
                            hash_int(&g, rr.iterations);
                            hash_int(&g, rr.accepted);
                            hash_int(&g, rr.termination);
                            printf("pref %ld %d %016llx %.17g\n", id, (int)st, (unsigned long long)g.h, rr.final_cost);
                            ++solves;
                        }
                        if (variant == 1 && n >= 10) {
                            subsfm_proj_stream_options so2;
                            hash g = { UINT64_C(0xcbf29ce484222325) };
                            int f;
                            subsfm_proj_stream_options_init(&so2);
                            so2.window = 1 + (int)(id % 5);
                            so2.depths = (int)(id % 3);
                            st = subsfm_proj_stream_state_size(&bytes, n, m);
                            if (st == SUBSFM_OK) st = subsfm_proj_stream_init(workspace(bytes), bytes, n, m, &so2);
                            for (f = 0; f < m && st == SUBSFM_OK; ++f)
                                st = subsfm_proj_stream_add_frame(workspace(bytes), u + (size_t)f * n * 2, n);
                            fill_nan(P, 12 * (size_t)m);
                            fill_nan(X, 4 * (size_t)n);
                            fill_nan(dep, (size_t)m * n);
                            fill_nan(prox, 12);
                            fill_nan(sh, 12);
                            memset(&info, 0, sizeof info);
                            info.struct_size = sizeof info;
                            if (st == SUBSFM_OK) st = subsfm_proj_stream_result(P, X, dep, &info, workspace(bytes));
                            if (st == SUBSFM_OK) st = subsfm_proj_stream_history(prox, sh, workspace(bytes));
                            hash_int(&g, st);
                            hash_doubles(&g, P, 12 * (size_t)m);
                            hash_doubles(&g, X, 4 * (size_t)n);
                            hash_doubles(&g, dep, (size_t)m * n);
                            hash_doubles(&g, prox, 12);
                            hash_doubles(&g, sh, 12);
                            hash_doubles(&g, &info.proximity, 5);
                            printf("pstream %ld %d %016llx %.17g\n", id, (int)st, (unsigned long long)g.h,
                                   info.proximity);
                            ++solves;
                        }
                    }
    return solves;
}

int main(int argc, char **argv)
{
    int quick = argc > 1 && strcmp(argv[1], "quick") == 0;
    long solves = run_smallbase(quick);
    solves += run_projective(quick);
    printf("total %ld\n", solves);
    return 0;
}
