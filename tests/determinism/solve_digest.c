/*
 * solve_digest.c - a fixed set of solves over every solver kind, at sizes that
 * reach every BLAS/LAPACK path the library takes (the dense planar factor, the
 * projective n x 3m SVD of 20 x 2000, the reduced camera systems above the
 * 64-row Cholesky cut), written out so that two runs can be compared bit for
 * bit.
 *
 *   solve_digest write FILE      run the solves, write every output to FILE
 *   solve_digest compare A B     per solve: identical bits, or the largest
 *                                difference relative to the output's max |v|;
 *                                exit 1 when any solve differs
 *
 * tests/determinism/run.sh runs `write` under OPENBLAS_NUM_THREADS=1 and 2
 * and compares: the header's determinism promise (include/subsfm.h,
 * "Determinism") says the bits may not depend on the BLAS thread count.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "subsfm.h"

#define MAX_RECORDS 128
#define NAME_LEN 56

typedef struct record {
    char name[NAME_LEN];
    int status;
    size_t count;
    double *v;
} record;

static record recs[MAX_RECORDS];
static int nrecs;

static void *xmalloc(size_t bytes)
{
    void *p = malloc(bytes ? bytes : 1);
    if (!p) { fprintf(stderr, "solve_digest: out of memory\n"); exit(2); }
    return p;
}

/* Appends one record per output array of a solve: nparts triples
 * (label, const double *values, size_t count). An error status keeps no
 * values (the outputs are untouched then). */
static void keep(const char *name, int status, int nparts, ...)
{
    static clock_t last;
    va_list ap;
    int k;
    if (getenv("SOLVE_DIGEST_TIMES") != NULL) /* CPU seconds since the previous solve */
        fprintf(stderr, "%-36s %.3f s\n", name, (double)(clock() - last) / CLOCKS_PER_SEC);
    va_start(ap, nparts);
    for (k = 0; k < nparts && nrecs < MAX_RECORDS; ++k) {
        record *r = &recs[nrecs++];
        const char *label = va_arg(ap, const char *);
        const double *p = va_arg(ap, const double *);
        const size_t c = va_arg(ap, size_t);
        snprintf(r->name, NAME_LEN, "%s: %s", name, label);
        r->status = status;
        r->count = status < 0 ? 0 : c;
        r->v = xmalloc(c * sizeof(double));
        memcpy(r->v, p, r->count * sizeof(double));
    }
    va_end(ap);
    last = clock();
}

/* --- small-baseline solves ------------------------------------------------ */

/* A calibrated scene (x, R, T, Z of the generator) and the solver's R, T, Z. */
typedef struct sb_arrays { double *x, *Rt, *Tt, *Zt, *R, *T, *Z; } sb_arrays;

static sb_arrays sb_arrays_alloc(int nf, int np)
{
    sb_arrays a;
    a.x = xmalloc(sizeof(double) * 2 * nf * np);
    a.Rt = xmalloc(sizeof(double) * 9 * nf);
    a.Tt = xmalloc(sizeof(double) * 3 * nf);
    a.Zt = xmalloc(sizeof(double) * np);
    a.R = xmalloc(sizeof(double) * 9 * nf);
    a.T = xmalloc(sizeof(double) * 3 * nf);
    a.Z = xmalloc(sizeof(double) * np);
    return a;
}

static void sb_arrays_free(sb_arrays *a)
{
    free(a->x); free(a->Rt); free(a->Tt); free(a->Zt); free(a->R); free(a->T); free(a->Z);
}

static void sb_case(const char *name, int nf, int np, int motion, double tau_max, double noise_px,
                    uint64_t seed, int method)
{
    subsfm_sb_scene_options so;
    subsfm_sb_options o;
    subsfm_sb_report rep;
    sb_arrays a = sb_arrays_alloc(nf, np);
    double *x = a.x, *Rt = a.Rt, *Tt = a.Tt, *Zt = a.Zt, *R = a.R, *T = a.T, *Z = a.Z, extra[8];
    size_t bytes;
    void *ws;
    int st;
    subsfm_sb_scene_options_init(&so);
    so.nf = nf; so.np = np; so.motion = motion; so.noise_px = noise_px; so.seed = seed;
    so.tau_min = 0.1; so.tau_max = tau_max;
    if (subsfm_sb_scene_generate(x, Rt, Tt, Zt, NULL, NULL, &so) != SUBSFM_OK) exit(2);
    subsfm_sb_options_init(&o);
    o.method = method;
    subsfm_sb_report_init(&rep);
    subsfm_sb_workspace_size(&bytes, nf, np, &o);
    ws = xmalloc(bytes);
    st = subsfm_sb_solve(R, T, Z, &rep, x, nf, np, NULL, &o, ws, bytes);
    extra[0] = rep.iterations; extra[1] = rep.motion; extra[2] = rep.residual; extra[3] = rep.noise_level;
    extra[4] = rep.singular_values[0]; extra[5] = rep.singular_values[1]; extra[6] = rep.singular_values[2];
    extra[7] = rep.far_points;
    keep(name, st, 4, "R", R, (size_t)9 * nf, "T", T, (size_t)3 * nf, "Z", Z, (size_t)np, "report", extra, (size_t)8);
    sb_arrays_free(&a);
    free(ws);
}

/* --- projective solves ---------------------------------------------------- */

static void proj_case(const char *name, int m, int n, double noise_px, uint64_t seed, int dual,
                      int depths, int accel, int fit)
{
    subsfm_proj_scene_options so;
    subsfm_proj_options o;
    subsfm_proj_info info = { sizeof info, 0, 0, 0, 0, 0, 0, 0, 0 };
    double *u = xmalloc(sizeof(double) * 2 * m * n), *XE = xmalloc(sizeof(double) * 4 * n);
    double *P = xmalloc(sizeof(double) * 12 * m), *X = xmalloc(sizeof(double) * 4 * n);
    double *dep = xmalloc(sizeof(double) * m * n), extra[6], M[16], inv = 0, rms = 0;
    size_t bytes;
    void *ws;
    int st;
    subsfm_proj_scene_options_init(&so);
    so.m = m; so.n = n; so.noise_px = noise_px; so.seed = seed;
    if (subsfm_proj_scene_generate(u, NULL, XE, &so) != SUBSFM_OK) exit(2);
    subsfm_proj_options_init(&o);
    o.dual = dual; o.depths = depths; o.acceleration = accel;
    subsfm_proj_workspace_size(&bytes, m, n, &o);
    ws = xmalloc(bytes);
    st = subsfm_proj_solve(P, X, dep, NULL, &info, u, m, n, &o, ws, bytes);
    extra[0] = info.iterations; extra[1] = info.proximity; extra[2] = info.sigma4;
    extra[3] = info.sigma_hat; extra[4] = info.depth_change; extra[5] = info.proximity_ratio;
    keep(name, st, 4, "P", P, (size_t)12 * m, "X", X, (size_t)4 * n, "depths", dep, (size_t)m * n, "info", extra, (size_t)6);
    if (fit && st >= 0) {
        char nm[NAME_LEN];
        memset(M, 0, sizeof M);
        st = subsfm_proj_euclidean_fit(&rms, M, NULL, X, XE, n);
        snprintf(nm, NAME_LEN, "%s euclidean_fit", name);
        keep(nm, st, 2, "rms", &rms, (size_t)1, "M", M, (size_t)16);
        st = subsfm_proj_invariant(&inv, X, n);
        snprintf(nm, NAME_LEN, "%s invariant", name);
        keep(nm, st, 1, "value", &inv, (size_t)1);
    }
    free(u); free(XE); free(P); free(X); free(dep); free(ws);
}

/* The robust mode (seeded subsets, inlier re-solves) or incomplete tracks
 * (every 5th entry past image 1 unobserved) of the batch solver. */
static void proj_variant_case(const char *name, int m, int n, uint64_t seed, int visible)
{
    subsfm_proj_scene_options so;
    subsfm_proj_options o;
    subsfm_proj_info info = { sizeof info, 0, 0, 0, 0, 0, 0, 0, 0 };
    double *u = xmalloc(sizeof(double) * 2 * m * n), *P = xmalloc(sizeof(double) * 12 * m);
    double *X = xmalloc(sizeof(double) * 4 * n), extra[2];
    unsigned char *vis = xmalloc((size_t)m * n);
    size_t bytes, k;
    void *ws;
    int st;
    subsfm_proj_scene_options_init(&so);
    so.m = m; so.n = n; so.noise_px = 1.0; so.seed = seed;
    if (subsfm_proj_scene_generate(u, NULL, NULL, &so) != SUBSFM_OK) exit(2);
    for (k = 0; k < (size_t)m * n; ++k) vis[k] = (unsigned char)(k < (size_t)2 * n || k % 5 != 0);
    for (k = 0; k < (size_t)n; k += 7) u[2 * (3 * (size_t)n + k)] += 40.0; /* outlier tracks in image 3 */
    subsfm_proj_options_init(&o);
    o.robust = !visible;
    if (visible) subsfm_proj_visible_workspace_size(&bytes, m, n, &o);
    else subsfm_proj_workspace_size(&bytes, m, n, &o);
    ws = xmalloc(bytes);
    st = visible ? subsfm_proj_solve_visible(P, X, NULL, NULL, &info, u, vis, m, n, &o, ws, bytes)
                 : subsfm_proj_solve(P, X, NULL, NULL, &info, u, m, n, &o, ws, bytes);
    extra[0] = info.iterations; extra[1] = info.sigma_hat;
    keep(name, st, 3, "P", P, (size_t)12 * m, "X", X, (size_t)4 * n, "info", extra, (size_t)2);
    free(u); free(P); free(X); free(vis); free(ws);
}

static void stream_case(const char *name, int m, int n, double noise_px, uint64_t seed)
{
    subsfm_proj_scene_options so;
    subsfm_proj_info info = { sizeof info, 0, 0, 0, 0, 0, 0, 0, 0 };
    double *u = xmalloc(sizeof(double) * 2 * m * n), *P = xmalloc(sizeof(double) * 12 * m);
    double *X = xmalloc(sizeof(double) * 4 * n), extra[2];
    size_t bytes;
    void *state;
    int st = SUBSFM_OK, i;
    subsfm_proj_scene_options_init(&so);
    so.m = m; so.n = n; so.noise_px = noise_px; so.seed = seed; so.slowly_varying = 1;
    if (subsfm_proj_scene_generate(u, NULL, NULL, &so) != SUBSFM_OK) exit(2);
    subsfm_proj_stream_state_size(&bytes, n, m);
    state = xmalloc(bytes);
    subsfm_proj_stream_init(state, bytes, n, m, NULL);
    for (i = 0; i < m && st >= 0; ++i) st = subsfm_proj_stream_add_frame(state, u + (size_t)2 * n * i, n);
    if (st >= 0) st = subsfm_proj_stream_result(P, X, NULL, &info, state);
    extra[0] = info.proximity; extra[1] = info.sigma_hat;
    keep(name, st, 3, "P", P, (size_t)12 * m, "X", X, (size_t)4 * n, "info", extra, (size_t)2);
    free(u); free(P); free(X); free(state);
}

/* --- refinements ---------------------------------------------------------- */

static double wobble(int k) { return 0.01 * sin(1.7 * k + 0.3); }

static void refine_case(const char *name, int nf, int np, uint64_t seed, int planar, int masked)
{
    subsfm_sb_scene_options so;
    subsfm_refine_options o;
    subsfm_refine_report rep;
    sb_arrays a = sb_arrays_alloc(nf, np);
    double *x = a.x, *Rt = a.Rt, *Tt = a.Tt, *Zt = a.Zt, *R = a.R, *T = a.T, *Z = a.Z;
    double *X = xmalloc(sizeof(double) * 3 * np), extra[4];
    unsigned char *vis = xmalloc((size_t)nf * np);
    size_t bytes;
    void *ws;
    int st, k;
    subsfm_sb_scene_options_init(&so);
    so.nf = nf; so.np = np; so.noise_px = 0.5; so.seed = seed;
    so.motion = planar ? SUBSFM_MOTION_PLANAR : SUBSFM_MOTION_GENERAL;
    if (subsfm_sb_scene_generate(x, Rt, Tt, Zt, NULL, NULL, &so) != SUBSFM_OK) exit(2);
    for (k = 0; k < 3 * nf; ++k) Tt[k] *= 1.0 + wobble(k);
    for (k = 0; k < np; ++k) Zt[k] *= 1.0 + wobble(k + 100);
    for (k = 0; k < nf * np; ++k) vis[k] = (k < np || (k * 7) % 11 != 0) ? 1 : 0;
    subsfm_refine_options_init(&o);
    o.focal_px = 250; o.planar = planar; o.loss = masked ? SUBSFM_LOSS_HUBER : SUBSFM_LOSS_NONE;
    subsfm_refine_report_init(&rep);
    subsfm_refine_workspace_size(&bytes, nf, np, &o);
    ws = xmalloc(bytes);
    st = subsfm_refine_solve_visible(R, T, Z, X, NULL, &rep, NULL, x, masked ? vis : NULL, Rt, Tt, Zt, NULL,
                                     NULL, nf, np, &o, ws, bytes);
    extra[0] = rep.iterations; extra[1] = rep.final_cost; extra[2] = rep.accepted; extra[3] = rep.termination;
    keep(name, st, 5, "R", R, (size_t)9 * nf, "T", T, (size_t)3 * nf, "Z", Z, (size_t)np, "X", X, (size_t)3 * np,
         "report", extra, (size_t)4);
    sb_arrays_free(&a);
    free(X); free(vis); free(ws);
}

static void refine_projective_case(const char *name, int m, int n, uint64_t seed)
{
    subsfm_proj_scene_options so;
    subsfm_refine_options o;
    subsfm_refine_report rep;
    double *u = xmalloc(sizeof(double) * 2 * m * n), *Pt = xmalloc(sizeof(double) * 12 * m);
    double *Xt = xmalloc(sizeof(double) * 4 * n), *P = xmalloc(sizeof(double) * 12 * m);
    double *X = xmalloc(sizeof(double) * 4 * n), extra[4];
    size_t bytes;
    void *ws;
    int st, k;
    subsfm_proj_scene_options_init(&so);
    so.m = m; so.n = n; so.noise_px = 1.0; so.seed = seed;
    if (subsfm_proj_scene_generate(u, Pt, Xt, &so) != SUBSFM_OK) exit(2);
    for (k = 12; k < 12 * m; ++k) Pt[k] *= 1.0 + wobble(k) * 0.1;
    for (k = 0; k < 3 * n; ++k) Xt[k] += 2.0 * wobble(k + 7);
    subsfm_refine_options_init(&o);
    subsfm_refine_report_init(&rep);
    subsfm_refine_projective_workspace_size(&bytes, m, n, &o);
    ws = xmalloc(bytes);
    st = subsfm_refine_projective_solve(P, X, &rep, NULL, u, Pt, Xt, m, n, &o, ws, bytes);
    extra[0] = rep.iterations; extra[1] = rep.final_cost; extra[2] = rep.accepted; extra[3] = rep.termination;
    keep(name, st, 3, "P", P, (size_t)12 * m, "X", X, (size_t)4 * n, "report", extra, (size_t)4);
    free(u); free(Pt); free(Xt); free(P); free(X); free(ws);
}

static void run_all(void)
{
    sb_case("sb general 8x20", 8, 20, SUBSFM_MOTION_GENERAL, 0.2, 0.5, 1, SUBSFM_SB_METHOD_AUTO);
    sb_case("sb general 10x2000", 10, 2000, SUBSFM_MOTION_GENERAL, 0.2, 1.0, 2, SUBSFM_SB_METHOD_AUTO);
    sb_case("sb linear 8x50", 8, 50, SUBSFM_MOTION_LINEAR, 0.2, 1.0, 3, SUBSFM_SB_METHOD_AUTO);
    sb_case("sb planar 10x400", 10, 400, SUBSFM_MOTION_PLANAR, 0.2, 1.0, 4, SUBSFM_SB_METHOD_AUTO);
    sb_case("sb planar 8x60 intersection", 8, 60, SUBSFM_MOTION_PLANAR, 0.2, 1.0, 5,
            SUBSFM_SB_METHOD_INTERSECTION);
    sb_case("sb planar 8x2000 linmotion", 8, 2000, SUBSFM_MOTION_PLANAR, 0.2, 1.0, 6, SUBSFM_SB_METHOD_AUTO);
    proj_case("proj 20x2000", 20, 2000, 0.5, 4, 0, SUBSFM_PROJ_DEPTHS_BALANCED, 5, 1);
    proj_case("proj 10x15", 10, 15, 1.0, 5, 0, SUBSFM_PROJ_DEPTHS_BALANCED, 5, 1);
    proj_case("proj dual 10x120", 10, 120, 1.0, 6, 1, SUBSFM_PROJ_DEPTHS_BALANCED, 5, 0);
    proj_case("proj relative 12x200", 12, 200, 1.0, 7, 0, SUBSFM_PROJ_DEPTHS_RELATIVE, 0, 0);
    proj_case("proj kinetic 40x600", 40, 600, 1.0, 8, 0, SUBSFM_PROJ_DEPTHS_KINETIC, 5, 0);
    proj_variant_case("proj robust 10x60", 10, 60, 16, 0);
    proj_variant_case("proj visible 12x200", 12, 200, 17, 1);
    stream_case("stream 25x500", 25, 500, 1.0, 9);
    refine_case("refine 8x20", 8, 20, 10, 0, 0);
    refine_case("refine 30x200", 30, 200, 11, 0, 0);
    refine_case("refine planar 20x100", 20, 100, 12, 1, 0);
    refine_case("refine visible 25x150", 25, 150, 13, 0, 1);
    refine_projective_case("refine projective 12x100", 12, 100, 14);
    refine_projective_case("refine projective 4x30", 4, 30, 15);
}

/* --- file format: per record name[NAME_LEN], status, count, doubles ------- */

static int write_records(const char *path)
{
    FILE *f = fopen(path, "wb");
    int k;
    if (!f) return 1;
    for (k = 0; k < nrecs; ++k) {
        fwrite(recs[k].name, 1, NAME_LEN, f);
        fwrite(&recs[k].status, sizeof(int), 1, f);
        fwrite(&recs[k].count, sizeof(size_t), 1, f);
        fwrite(recs[k].v, sizeof(double), recs[k].count, f);
    }
    return fclose(f) != 0;
}

static int read_records(const char *path, record *out, int *n)
{
    FILE *f = fopen(path, "rb");
    *n = 0;
    if (!f) return 1;
    while (*n < MAX_RECORDS && fread(out[*n].name, 1, NAME_LEN, f) == NAME_LEN) {
        record *r = &out[*n];
        if (fread(&r->status, sizeof(int), 1, f) != 1 || fread(&r->count, sizeof(size_t), 1, f) != 1) break;
        r->v = xmalloc(r->count * sizeof(double));
        if (fread(r->v, sizeof(double), r->count, f) != r->count) break;
        ++*n;
    }
    fclose(f);
    return 0;
}

/* Largest |a - b| over the record, relative to its largest |a|. */
static double max_relative_difference(const record *a, const record *b)
{
    double dmax = 0.0, amax = 0.0;
    size_t k;
    for (k = 0; k < a->count; ++k) {
        double d = fabs(a->v[k] - b->v[k]);
        if (fabs(a->v[k]) > amax) amax = fabs(a->v[k]);
        if (d > dmax || d != d) dmax = d;
    }
    return amax > 0.0 ? dmax / amax : dmax;
}

static int compare(const char *pa, const char *pb)
{
    static record a[MAX_RECORDS], b[MAX_RECORDS];
    int na, nb, k, differ = 0;
    if (read_records(pa, a, &na) || read_records(pb, b, &nb) || na != nb || na == 0) {
        fprintf(stderr, "solve_digest: cannot read %s / %s or they hold different solve lists\n", pa, pb);
        return 2;
    }
    for (k = 0; k < na; ++k) {
        int same = a[k].status == b[k].status && a[k].count == b[k].count &&
                   memcmp(a[k].v, b[k].v, a[k].count * sizeof(double)) == 0;
        if (same)
            printf("  %-44s status %3d  identical bits\n", a[k].name, a[k].status);
        else if (a[k].count != b[k].count || a[k].status != b[k].status)
            printf("  %-44s status %3d vs %3d  DIFFERENT\n", a[k].name, a[k].status, b[k].status);
        else
            printf("  %-44s status %3d  DIFFERENT: max relative difference %.3g\n", a[k].name, a[k].status,
                   max_relative_difference(&a[k], &b[k]));
        differ |= !same;
    }
    return differ;
}

int main(int argc, char **argv)
{
    if (argc == 3 && strcmp(argv[1], "write") == 0) {
        run_all();
        return write_records(argv[2]);
    }
    if (argc == 4 && strcmp(argv[1], "compare") == 0) return compare(argv[2], argv[3]);
    fprintf(stderr, "usage: solve_digest write FILE | compare A B\n");
    return 2;
}
