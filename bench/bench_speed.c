/* bench_speed.c - issue 12's speed table: every solver row at every size, the
 * library under test beside a baseline library loaded in the same process
 * (dlopen, RTLD_LOCAL: both export the same names), on the same scenes.
 *
 *   bench_speed time  NEW.so [BASE.so] [MAXNP] [quick]
 *       median CPU and wall time per solve (one core: run with
 *       OPENBLAS_NUM_THREADS=1), NEW and BASE interleaved scene by scene, and the
 *       largest relative difference of the outputs (R, T, Z) between the two;
 *   bench_speed count NEW.so [BASE.so] [MAXNP] [quick]
 *       under `valgrind --tool=callgrind --collect-atstart=no`: the solves of a
 *       few scenes per row and library are collected and dumped as
 *       "LIB|ROW|NP|NF|SCENES" (bench/bench_speed.sh reads the dumps).
 * Prints one tab-separated line per row, library and size; bench/bench_speed.sh
 * (SUBSFM_BENCH_ONLY=speed make bench) builds the baseline commit, runs both
 * modes and bench/speed_table.py prints the Markdown table with ratios and the
 * fitted log-log slope against np.
 *
 * Adding rows (other solver families): write a `family` (bind the symbols it
 * needs with dlsym, draw a scene, solve it, compare two answers) and append
 * rows naming it to `rows` below; a library that lacks a symbol skips the row
 * ("-" in the table). Scenes are drawn with the NEW library's generator, so
 * both libraries solve the same data. SUBSFM_SPEED_ROWS=TEXT runs only the
 * rows whose name contains TEXT. */
#define _POSIX_C_SOURCE 200112L
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "subsfm.h"
#include "bench_util.h"
#include <valgrind/callgrind.h>

/* ---- the libraries --------------------------------------------------------------- */

typedef struct lib {
    const char *label;
    void *h;
} lib;

typedef void (*any_fn)(void);

/* The function `name` of the library, or NULL (dlsym's object pointer copied
 * into a function pointer: ISO C has no conversion between the two). */
static any_fn sym(const lib *l, const char *name)
{
    void *p = l->h ? dlsym(l->h, name) : NULL;
    any_fn f = NULL;
    if (p) memcpy(&f, &p, sizeof f);
    return f;
}

static int lib_open(lib *l, const char *label, const char *path)
{
    l->label = label;
    l->h = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!l->h) fprintf(stderr, "bench_speed: %s: %s\n", path, dlerror());
    return l->h != NULL;
}

/* ---- a solver family ------------------------------------------------------------- */

typedef struct row row;
typedef struct family {
    /* the per-(library, scene) state: inputs, outputs, workspace; NULL when the
     * library cannot run the row (missing symbol, workspace above the cap) */
    void *(*setup)(const row *r, const lib *l, const lib *gen, int np, int nf, unsigned seed);
    int (*solve)(void *c);                 /* the timed call; its status */
    double (*diff)(const void *a, const void *b); /* largest relative output difference */
    size_t (*bytes)(const void *c);        /* workspace */
    void (*teardown)(void *c);
} family;

struct row {
    const char *name;
    const family *fam;
    int method, motion;          /* sb: the options' method and motion */
    int scene_motion;            /* sb: the generator's motion */
};

/* ---- small-baseline family (subsfm_sb_solve) ----------------------------------------- */

typedef void (*sb_opts_init_fn)(subsfm_sb_options *);
typedef void (*sb_rep_init_fn)(subsfm_sb_report *);
typedef subsfm_status (*sb_ws_fn)(size_t *, int, int, const subsfm_sb_options *);
typedef subsfm_status (*sb_solve_fn)(double *, double *, double *, subsfm_sb_report *, const double *, int, int,
                                     const double *, const subsfm_sb_options *, void *, size_t);
typedef void (*sb_scene_init_fn)(subsfm_sb_scene_options *);
typedef subsfm_status (*sb_scene_fn)(double *, double *, double *, double *, double *, double *,
                                     const subsfm_sb_scene_options *);

/* Workspaces above this are not attempted (the dense planar methods of the
 * baseline at 10^4 points would need gigabytes). */
#define SB_MAX_BYTES ((size_t)1 << 31)

typedef struct sb_case {
    int np, nf, status;
    double *x, *R, *T, *Z;
    void *ws;
    size_t bytes;
    subsfm_sb_options o;
    sb_solve_fn solve;
    sb_rep_init_fn rep_init;
} sb_case;

static void sb_teardown(void *p)
{
    sb_case *c = p;
    if (!c) return;
    free(c->x); free(c->R); free(c->T); free(c->Z); free(c->ws); free(c);
}

static void *sb_setup(const row *r, const lib *l, const lib *gen, int np, int nf, unsigned seed)
{
    sb_opts_init_fn oi = (sb_opts_init_fn)sym(l, "subsfm_sb_options_init");
    sb_ws_fn wsz = (sb_ws_fn)sym(l, "subsfm_sb_workspace_size");
    sb_scene_init_fn si = (sb_scene_init_fn)sym(gen, "subsfm_sb_scene_options_init");
    sb_scene_fn sg = (sb_scene_fn)sym(gen, "subsfm_sb_scene_generate");
    subsfm_sb_scene_options so;
    sb_case *c;
    if (!oi || !wsz || !si || !sg || !sym(l, "subsfm_sb_solve")) return NULL;
    c = calloc(1, sizeof *c);
    c->np = np;
    c->nf = nf;
    c->solve = (sb_solve_fn)sym(l, "subsfm_sb_solve");
    c->rep_init = (sb_rep_init_fn)sym(l, "subsfm_sb_report_init");
    oi(&c->o);
    c->o.method = r->method;
    c->o.motion = r->motion;
    if (wsz(&c->bytes, nf, np, &c->o) != SUBSFM_OK || c->bytes > SB_MAX_BYTES) { free(c); return NULL; }
    c->x = malloc(sizeof(double) * 2 * (size_t)nf * np);
    c->R = malloc(sizeof(double) * 9 * (size_t)nf);
    c->T = malloc(sizeof(double) * 3 * (size_t)nf);
    c->Z = malloc(sizeof(double) * (size_t)np);
    c->ws = aligned(c->bytes);
    si(&so);
    so.np = np;
    so.nf = nf;
    so.motion = r->scene_motion;
    so.tau_min = 0.1;
    so.tau_max = 0.2;
    so.noise_px = 1.0;
    so.seed = seed;
    if (!c->x || !c->ws || sg(c->x, c->R, c->T, c->Z, NULL, NULL, &so) != SUBSFM_OK) { sb_teardown(c); return NULL; }
    return c;
}

static int sb_solve(void *p)
{
    sb_case *c = p;
    subsfm_sb_report rep;
    if (c->rep_init) c->rep_init(&rep);
    else { memset(&rep, 0, sizeof rep); rep.struct_size = sizeof rep; }
    c->status = c->solve(c->R, c->T, c->Z, &rep, c->x, c->nf, c->np, NULL, &c->o, c->ws, c->bytes);
    return c->status;
}

static double rel_diff(const double *a, const double *b, size_t n)
{
    double d = 0.0, s = 0.0;
    size_t i;
    for (i = 0; i < n; ++i) {
        if (fabs(a[i] - b[i]) > d || a[i] != a[i] || b[i] != b[i]) d = fabs(a[i] - b[i]);
        if (fabs(b[i]) > s) s = fabs(b[i]);
    }
    return s > 0.0 ? d / s : d;
}

static double sb_diff(const void *pa, const void *pb)
{
    const sb_case *a = pa, *b = pb;
    double d = 0.0, e;
    if (a->status < 0 || b->status < 0) return a->status == b->status ? 0.0 : HUGE_VAL;
    e = rel_diff(a->R, b->R, 9 * (size_t)a->nf); if (e > d) d = e;
    e = rel_diff(a->T, b->T, 3 * (size_t)a->nf); if (e > d) d = e;
    e = rel_diff(a->Z, b->Z, (size_t)a->np); if (e > d) d = e;
    return d;
}

static size_t sb_bytes(const void *p) { return ((const sb_case *)p)->bytes; }

static const family sb_family = { sb_setup, sb_solve, sb_diff, sb_bytes, sb_teardown };

static const row rows[] = {
    { "sb auto (planar scene)", &sb_family, SUBSFM_SB_METHOD_AUTO, SUBSFM_MOTION_AUTO, SUBSFM_MOTION_PLANAR },
    { "sb auto (general scene)", &sb_family, SUBSFM_SB_METHOD_AUTO, SUBSFM_MOTION_AUTO, SUBSFM_MOTION_GENERAL },
    { "sb general", &sb_family, SUBSFM_SB_METHOD_GENERAL, SUBSFM_MOTION_GENERAL, SUBSFM_MOTION_GENERAL },
    { "sb linear", &sb_family, SUBSFM_SB_METHOD_LINEAR, SUBSFM_MOTION_LINEAR, SUBSFM_MOTION_LINEAR },
    { "sb linear_motion (planar)", &sb_family, SUBSFM_SB_METHOD_LINEAR_MOTION, SUBSFM_MOTION_PLANAR, SUBSFM_MOTION_PLANAR },
    { "sb hybrid", &sb_family, SUBSFM_SB_METHOD_HYBRID, SUBSFM_MOTION_PLANAR, SUBSFM_MOTION_PLANAR },
    { "sb multiple_b", &sb_family, SUBSFM_SB_METHOD_MULTIPLE_B, SUBSFM_MOTION_PLANAR, SUBSFM_MOTION_PLANAR },
    { "sb single_b", &sb_family, SUBSFM_SB_METHOD_SINGLE_B, SUBSFM_MOTION_PLANAR, SUBSFM_MOTION_PLANAR },
    { "sb intersection", &sb_family, SUBSFM_SB_METHOD_INTERSECTION, SUBSFM_MOTION_PLANAR, SUBSFM_MOTION_PLANAR },
};

/* ---- the runs ---------------------------------------------------------------------- */

static const int sizes[] = { 20, 100, 1000, 10000, 100000 };
#define NF 8

/* Scenes per size (timing; counting takes a few). */
static int scenes_for(int np, int quick, int counting)
{
    if (counting) return np <= 20 ? 5 : 1;
    if (np <= 20) return quick ? 21 : 201;
    if (np <= 100) return quick ? 7 : 41;
    if (np <= 1000) return quick ? 3 : 11;
    if (np <= 10000) return quick ? 1 : 5;
    return quick ? 1 : 3;
}

static void run_row(const row *r, lib *libs, int nl, int np, int quick, int counting)
{
    const int scenes = scenes_for(np, quick, counting);
    double *cpu[2], *wall[2], dmax = 0.0;
    size_t bytes[2] = { 0, 0 };
    int li, s, ok[2] = { 0, 0 }, ran[2] = { 0, 0 };
    for (li = 0; li < nl; ++li) {
        cpu[li] = calloc(scenes, sizeof(double));
        wall[li] = calloc(scenes, sizeof(double));
    }
    /* timing: the libraries interleaved scene by scene (same load); counting:
     * one library after the other, each dumped alone */
    for (s = 0; s < scenes * (counting ? nl : 1); ++s) {
        void *c[2] = { NULL, NULL };
        const int scene = counting ? s % scenes : s, l0 = counting ? s / scenes : 0, l1 = counting ? l0 + 1 : nl;
        for (li = l0; li < l1; ++li) {
            double w0, c0;
            c[li] = r->fam->setup(r, &libs[li], &libs[0], np, NF, 9000u + (unsigned)scene);
            if (!c[li]) continue;
            bytes[li] = r->fam->bytes(c[li]);
            if (scene == 0 && !counting) r->fam->solve(c[li]); /* warm-up */
            if (counting) CALLGRIND_TOGGLE_COLLECT;
            w0 = clock_s(CLOCK_MONOTONIC);
            c0 = clock_s(CLOCK_THREAD_CPUTIME_ID);
            if (r->fam->solve(c[li]) >= 0) ++ok[li];
            cpu[li][ran[li]] = clock_s(CLOCK_THREAD_CPUTIME_ID) - c0;
            wall[li][ran[li]] = clock_s(CLOCK_MONOTONIC) - w0;
            if (counting) CALLGRIND_TOGGLE_COLLECT;
            ++ran[li];
        }
        if (counting && scene == scenes - 1 && ran[l0] > 0) {
            char name[256];
            snprintf(name, sizeof name, "%s|%s|%d|%d|%d", libs[l0].label, r->name, np, NF, ran[l0]);
            CALLGRIND_DUMP_STATS_AT(name);
        }
        if (nl == 2 && c[0] && c[1]) {
            double d = r->fam->diff(c[0], c[1]);
            if (d > dmax || d != d) dmax = d;
        }
        for (li = 0; li < nl; ++li) r->fam->teardown(c[li]);
    }
    for (li = 0; li < nl; ++li) {
        if (ran[li] > 0) {
            qsort(cpu[li], ran[li], sizeof(double), cmp_double);
            qsort(wall[li], ran[li], sizeof(double), cmp_double);
            printf("%s\t%s\t%d\t%d\t%d\t%d\t%.3f\t%.3f\t%zu\t%.3g\n", libs[li].label, r->name, np, NF, ran[li], ok[li],
                   1e6 * cpu[li][ran[li] / 2], 1e6 * wall[li][ran[li] / 2], bytes[li], nl == 2 ? dmax : 0.0);
        } else {
            printf("%s\t%s\t%d\t%d\t0\t0\t-\t-\t-\t-\n", libs[li].label, r->name, np, NF);
        }
        fflush(stdout);
        free(cpu[li]);
        free(wall[li]);
    }
}

int main(int argc, char **argv)
{
    lib libs[2];
    int nl = 0, counting, quick = 0, maxnp = 100000, i, a;
    size_t ri;
    if (argc < 3 || (strcmp(argv[1], "time") != 0 && strcmp(argv[1], "count") != 0)) {
        fprintf(stderr, "usage: bench_speed time|count NEW.so [BASE.so] [MAXNP] [quick]\n");
        return 2;
    }
    counting = strcmp(argv[1], "count") == 0;
    if (!lib_open(&libs[nl++], "new", argv[2])) return 1;
    for (a = 3; a < argc; ++a) {
        if (strcmp(argv[a], "quick") == 0) quick = 1;
        else if (strchr(argv[a], '/') || strstr(argv[a], ".so")) {
            if (!lib_open(&libs[nl++], "base", argv[a])) return 1;
        } else maxnp = atoi(argv[a]);
    }
    printf("lib\trow\tnp\tnf\tscenes\tok\tcpu_us\twall_us\tbytes\tmax_rel_diff\n");
    for (ri = 0; ri < sizeof rows / sizeof rows[0]; ++ri) {
        const char *only = getenv("SUBSFM_SPEED_ROWS"); /* a substring of the row names to run */
        if (only && *only && !strstr(rows[ri].name, only)) continue;
        for (i = 0; i < (int)(sizeof sizes / sizeof sizes[0]); ++i)
            if (sizes[i] <= maxnp) run_row(&rows[ri], libs, nl, sizes[i], quick, counting);
    }
    return 0;
}
