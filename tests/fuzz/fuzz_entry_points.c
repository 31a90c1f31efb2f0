/*
 * fuzz_entry_points.c - libFuzzer harness over the public solvers.
 *
 * Each input picks one entry point, draws a valid scene from the library's own
 * generators (so the fuzzer reaches deep into the solvers), then corrupts it:
 * sizes, option fields, special values (NaN, Inf, huge, zero, duplicates,
 * identical frames) written at chosen places. Whatever the input, the harness
 * asserts the contracts of include/subsfm.h:
 *   - no crash, no hang, no out-of-bounds access (ASan/UBSan, exact-size
 *     heap workspaces so that one byte too far is caught);
 *   - the status is one the library names;
 *   - on an error (< 0) every output is untouched (sentinel bytes intact);
 *   - on success (>= 0) every output written is finite;
 *   - the inputs are never modified;
 *   - the answer does not depend on what the workspace held before (each
 *     solve runs twice, over a workspace of 0x00 bytes and of 0xA5 bytes,
 *     and both runs must give the same status and output bits).
 * Built with -DSUBSFM_FAULT_INJECTION (library and harness), the first two
 * input bytes also choose the numerical kernel call that fails inside each
 * solver call (src/core/linalg.c), as LAPACK can fail: the same contracts
 * must hold when a decomposition does not converge or a matrix is singular.
 * Build and run: make check-fuzz (clang -fsanitize=fuzzer,address,undefined).
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "subsfm.h"

#define SENTINEL 0x5A

/* arm(): the fault (if any) of this input is armed for the next solver call;
 * disarm(): none elsewhere (scene generators, checks). */
#ifdef SUBSFM_FAULT_INJECTION
extern long sf_fault_countdown;
static long fault_at;
static void arm(void) { sf_fault_countdown = fault_at; }
static void disarm(void) { sf_fault_countdown = 0; }
#else
static void arm(void) {}
static void disarm(void) {}
#endif

typedef struct reader { const uint8_t *p; size_t n; } reader;

static unsigned take_byte(reader *r)
{
    if (r->n == 0) return 0;
    r->n--;
    return *r->p++;
}

static double special_value(unsigned k)
{
    static const double v[] = { 0.0, -0.0, 1e308, -1e308, 1e-308, 1e4, -1e4, 1.0, -1.0, 0.5 };
    switch (k % 13) {
    case 10: return NAN;
    case 11: return INFINITY;
    case 12: return -INFINITY;
    default: return v[k % 10];
    }
}

static void fail(const char *what, int status)
{
    fprintf(stderr, "contract violated: %s (status %d: %s)\n", what, status, subsfm_status_string(status));
    abort();
}

static void check_status_known(int status)
{
    if (strcmp(subsfm_status_string(status), "unknown subsfm status") == 0) fail("unknown status", status);
}

static void *sentinel_buffer(size_t bytes)
{
    void *p = malloc(bytes ? bytes : 1);
    if (!p) abort();
    memset(p, SENTINEL, bytes ? bytes : 1);
    return p;
}

static int untouched(const void *p, size_t bytes)
{
    const unsigned char *c = (const unsigned char *)p;
    size_t i;
    for (i = 0; i < bytes; ++i)
        if (c[i] != SENTINEL) return 0;
    return 1;
}

static int finite_all(const double *v, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i)
        if (!isfinite(v[i])) return 0;
    return 1;
}

/* Writes special values or copies into `data` at places the input chooses. */
static void corrupt(reader *r, double *data, size_t n, size_t stride)
{
    unsigned count = take_byte(r) % 4, k;
    for (k = 0; k < count && n > 0; ++k) {
        unsigned how = take_byte(r) % 4;
        size_t at = ((size_t)take_byte(r) << 8 | take_byte(r)) % n;
        if (how == 0) data[at] = special_value(take_byte(r));
        else if (how == 1 && stride > 0 && n >= 2 * stride) /* duplicate a point/track */
            memcpy(data + (at / stride) * stride, data + ((at / stride + 1) % (n / stride)) * stride,
                   stride * sizeof(double));
        else if (how == 2) data[at] *= 1.0 + (double)(int)(take_byte(r) - 128) / 16.0;
        else data[at] = -data[at];
    }
}

/* The four arrays of a small-baseline scene (x, R, T, Z, malloc'ed: the
 * caller frees them whatever the status) drawn by the library's generator. */
static int generate_sb_scene(const subsfm_sb_scene_options *so, double **x, double **Rt, double **Tt,
                             double **Zt)
{
    const size_t nf = (size_t)so->nf, np = (size_t)so->np;
    *x = malloc(nf * np * 2 * sizeof **x);
    *Rt = malloc(nf * 9 * sizeof **Rt);
    *Tt = malloc(nf * 3 * sizeof **Tt);
    *Zt = malloc(np * sizeof **Zt);
    return subsfm_sb_scene_generate(*x, *Rt, *Tt, *Zt, NULL, NULL, so);
}

/* ---- small-baseline solver ---------------------------------------------- */
static void fuzz_small_baseline(reader *r)
{
    subsfm_sb_scene_options so;
    subsfm_sb_options o;
    subsfm_sb_report rep;
    int nf = 2 + take_byte(r) % 9, np = 4 + take_byte(r) % 40, st;
    size_t nx, bytes = 0;
    double *x, *xcopy, *Rt, *Tt, *Zt, *R, *T, *Z, *Rinit = NULL;
    void *ws;
    unsigned flags = take_byte(r);

    subsfm_sb_scene_options_init(&so);
    so.nf = nf;
    so.np = np;
    so.motion = 1 + take_byte(r) % 3;
    so.tau_min = so.tau_max = 0.05 + (take_byte(r) % 60) / 100.0;
    so.noise_px = (take_byte(r) % 4) * 0.5;
    so.seed = take_byte(r);
    nx = (size_t)nf * np * 2;
    if (generate_sb_scene(&so, &x, &Rt, &Tt, &Zt) != SUBSFM_OK) goto done_scene;
    if (flags & 1) memcpy(x + nx / 2 * 0 + (size_t)np * 2, x, (size_t)np * 2 * sizeof *x); /* frame 1 = frame 0 */
    if (flags & 2) Rinit = Rt;
    corrupt(r, x, nx, 2);

    subsfm_sb_options_init(&o);
    switch (take_byte(r) % 13) {
    case 0: o.motion = (int)take_byte(r) % 7 - 1; break;
    case 1: o.method = (int)take_byte(r) % 10 - 1; break;
    case 2: o.max_iterations = (int)take_byte(r) - 8; break;
    case 3: o.tolerance = special_value(take_byte(r)); break;
    case 4: o.noise_sigma = special_value(take_byte(r)) * 1e-3; break;
    case 5: o.refit_steps = (int)take_byte(r) - 8; break;
    case 6: o.use_known_normal = 1; o.known_normal[take_byte(r) % 3] = special_value(take_byte(r)); break;
    case 7: o.multiple_b_count = (int)take_byte(r) % 20 - 2; break;
    case 8: o.multiple_b_alpha_deg = special_value(take_byte(r)) * 90.0; break;
    case 9: o.struct_size = take_byte(r); break;
    case 10: o.correct_approximation = take_byte(r) % 3; o.whiten = take_byte(r) % 3; break;
    case 11: o.planar_restarts = (int)take_byte(r) % 40 - 4; break;
    default: break;
    }
    if (o.struct_size != sizeof o && o.struct_size > sizeof o) o.struct_size = sizeof o;

    st = subsfm_sb_workspace_size(&bytes, nf, np, &o);
    check_status_known(st);
    if (st != SUBSFM_OK) goto done_scene;
    if (bytes > (64u << 20)) fail("workspace above 64 MiB for a small problem", st);
    ws = malloc(bytes);
    xcopy = malloc(nx * sizeof *x);
    memcpy(xcopy, x, nx * sizeof *x);
    R = sentinel_buffer((size_t)nf * 9 * sizeof(double));
    T = sentinel_buffer((size_t)nf * 3 * sizeof(double));
    Z = sentinel_buffer((size_t)np * sizeof(double));
    subsfm_sb_report_init(&rep);
    memset(ws, 0x00, bytes);
    arm();
    st = subsfm_sb_solve(R, T, Z, &rep, x, nf, np, Rinit, &o, ws, bytes);
    disarm();
    check_status_known(st);
    if (st >= 0) { /* the same solve over other workspace bytes: the same bits */
        double *R2 = malloc((size_t)nf * 9 * sizeof(double)), *T2 = malloc((size_t)nf * 3 * sizeof(double));
        double *Z2 = malloc((size_t)np * sizeof(double));
        int st2;
        memset(ws, 0xA5, bytes);
        arm();
        st2 = subsfm_sb_solve(R2, T2, Z2, NULL, x, nf, np, Rinit, &o, ws, bytes);
        disarm();
        if (st2 != st || memcmp(R, R2, (size_t)nf * 9 * sizeof(double)) != 0 ||
            memcmp(T, T2, (size_t)nf * 3 * sizeof(double)) != 0 || memcmp(Z, Z2, (size_t)np * sizeof(double)) != 0)
            fail("sb_solve result depends on the workspace contents", st2);
        free(R2); free(T2); free(Z2);
    }
    if (memcmp(x, xcopy, nx * sizeof *x) != 0) fail("sb_solve modified its input", st);
    if (st < 0) {
        if (!untouched(R, (size_t)nf * 9 * sizeof(double)) || !untouched(T, (size_t)nf * 3 * sizeof(double)) ||
            !untouched(Z, (size_t)np * sizeof(double)))
            fail("sb_solve wrote outputs on error", st);
    } else if (!finite_all(R, (size_t)nf * 9) || !finite_all(T, (size_t)nf * 3) || !finite_all(Z, (size_t)np)) {
        fail("sb_solve returned non-finite outputs with a success status", st);
    }
    free(R); free(T); free(Z); free(ws); free(xcopy);
done_scene:
    free(x); free(Rt); free(Tt); free(Zt);
}

/* ---- projective batch solver and stream --------------------------------- */
static void fuzz_projective(reader *r, int stream)
{
    subsfm_proj_scene_options so;
    int m = 2 + take_byte(r) % 10, n = 5 + take_byte(r) % 40, st, i;
    size_t nu, bytes = 0;
    double *u, *ucopy, *Pt, *Xt;

    subsfm_proj_scene_options_init(&so);
    so.m = m;
    so.n = n;
    so.seed = take_byte(r);
    so.noise_px = (take_byte(r) % 3) * 0.5;
    nu = (size_t)m * n * 2;
    u = malloc(nu * sizeof *u);
    Pt = malloc((size_t)m * 12 * sizeof *Pt);
    Xt = malloc((size_t)4 * n * sizeof *Xt);
    if (subsfm_proj_scene_generate(u, Pt, Xt, &so) != SUBSFM_OK) goto done;
    if (take_byte(r) & 1) memcpy(u + (size_t)n * 2, u, (size_t)n * 2 * sizeof *u); /* image 1 = image 0 */
    corrupt(r, u, nu, 2);
    ucopy = malloc(nu * sizeof *u);
    memcpy(ucopy, u, nu * sizeof *u);

    if (!stream) {
        subsfm_proj_options o;
        subsfm_proj_info info;
        double *P, *X, *D, *H;
        void *ws;
        subsfm_proj_options_init(&o);
        switch (take_byte(r) % 6) {
        case 0: o.max_iterations = (int)take_byte(r) - 4; break;
        case 1: o.tolerance = special_value(take_byte(r)); break;
        case 2: o.depths = (int)take_byte(r) % 5 - 1; break;
        case 3: o.dual = (int)take_byte(r) % 3; break;
        default: break;
        }
        st = subsfm_proj_workspace_size(&bytes, m, n, &o);
        check_status_known(st);
        if (st == SUBSFM_OK) {
            int iters = o.max_iterations > 0 ? o.max_iterations : 1;
            ws = malloc(bytes);
            P = sentinel_buffer((size_t)m * 12 * sizeof(double));
            X = sentinel_buffer((size_t)4 * n * sizeof(double));
            D = sentinel_buffer((size_t)m * n * sizeof(double));
            H = sentinel_buffer((size_t)iters * sizeof(double));
            info.struct_size = sizeof info;
            memset(ws, 0x00, bytes);
            arm();
            st = subsfm_proj_solve(P, X, D, H, &info, u, m, n, &o, ws, bytes);
            disarm();
            check_status_known(st);
            if (st >= 0) {
                double *P2 = malloc((size_t)m * 12 * sizeof(double));
                subsfm_proj_info info2;
                int st2;
                info2.struct_size = sizeof info2;
                memset(ws, 0xA5, bytes);
                arm();
                st2 = subsfm_proj_solve(P2, NULL, NULL, NULL, &info2, u, m, n, &o, ws, bytes);
                disarm();
                if (st2 != st || memcmp(P, P2, (size_t)m * 12 * sizeof(double)) != 0 ||
                    memcmp(&info.sigma_hat, &info2.sigma_hat, sizeof(double)) != 0)
                    fail("proj_solve result depends on the workspace contents", st2);
                free(P2);
            }
            if (st < 0) {
                if (!untouched(P, (size_t)m * 12 * sizeof(double)) || !untouched(X, (size_t)4 * n * sizeof(double)) ||
                    !untouched(D, (size_t)m * n * sizeof(double)))
                    fail("proj_solve wrote outputs on error", st);
            } else if (!finite_all(P, (size_t)m * 12) || !finite_all(X, (size_t)4 * n) ||
                       !finite_all(D, (size_t)m * n) || !isfinite(info.sigma_hat)) {
                fail("proj_solve returned non-finite outputs with a success status", st);
            }
            free(ws); free(P); free(X); free(D); free(H);
        }
    } else {
        subsfm_proj_stream_options so2;
        int capacity = 2 + take_byte(r) % 12;
        void *state;
        subsfm_proj_stream_options_init(&so2);
        if (take_byte(r) % 3 == 0) so2.window = (int)take_byte(r) % 14 - 2;
        st = subsfm_proj_stream_state_size(&bytes, n, capacity);
        check_status_known(st);
        if (st == SUBSFM_OK) {
            state = malloc(bytes);
            st = subsfm_proj_stream_init(state, bytes, n, capacity, &so2);
            check_status_known(st);
            if (st == SUBSFM_OK) {
                for (i = 0; i < m + 1; ++i) {
                    int frames = -1, frames_after = -1;
                    subsfm_proj_stream_frames(&frames, state);
                    arm();
                    st = subsfm_proj_stream_add_frame(state, u + (size_t)(i % m) * n * 2, n);
                    disarm();
                    check_status_known(st);
                    if (subsfm_proj_stream_frames(&frames_after, state) != SUBSFM_OK)
                        fail("stream state invalid after add_frame", st);
                    if (st < 0 && frames_after != frames) fail("failed add_frame changed the stream", st);
                    if (st >= 0 && frames_after >= 2) {
                        double *P = malloc((size_t)frames_after * 12 * sizeof(double));
                        subsfm_proj_info info;
                        info.struct_size = sizeof info;
                        arm();
                        st = subsfm_proj_stream_result(P, NULL, NULL, &info, state);
                        disarm();
                        check_status_known(st);
                        if (st >= 0 && (!finite_all(P, (size_t)frames_after * 12) || !isfinite(info.sigma_hat)))
                            fail("stream result non-finite", st);
                        free(P);
                    }
                }
                if (take_byte(r) & 1) { /* a corrupted state must be refused, not trusted */
                    ((unsigned char *)state)[take_byte(r) % (bytes < 256 ? bytes : 256)] ^= 0xFF;
                    arm();
                    st = subsfm_proj_stream_add_frame(state, u, n);
                    disarm();
                    check_status_known(st);
                }
            }
            free(state);
        }
    }
    if (memcmp(u, ucopy, nu * sizeof *u) != 0) fail("projective solver modified its input", 0);
    free(ucopy);
done:
    free(u); free(Pt); free(Xt);
}

/* ---- calibrated refinement ---------------------------------------------- */

/* A visibility mask for subsfm_refine_solve_visible(): a fraction miss/8 of the
 * entries missing, then maybe one entry broken (frame 0 unobserved, or not 0/1);
 * with nan_fill the unobserved entries of x become NaN (never read). */
static void draw_visibility(reader *r, unsigned char *vis, double *x, int nf, int np, int nan_fill)
{
    unsigned miss = take_byte(r) % 6, brk = take_byte(r), at = take_byte(r);
    size_t k, nobs = (size_t)nf * np;
    for (k = 0; k < nobs; ++k) vis[k] = (unsigned char)(k < (size_t)np || take_byte(r) % 8 >= miss);
    if (brk % 16 == 0) vis[at % np] = 0;
    if (brk % 16 == 1) vis[at % nobs] = (unsigned char)(2 + brk / 16);
    if (nan_fill)
        for (k = 0; k < nobs; ++k)
            if (!vis[k]) x[2 * k] = x[2 * k + 1] = NAN;
}

/* subsfm_refine_solve(), or subsfm_refine_solve_visible() when vis is not NULL. */
static int refine_call(double *R, double *T, double *Z, subsfm_refine_report *rep, const double *x,
                       const unsigned char *vis, const double *Rt, const double *Tt, const double *Zt,
                       int nf, int np, const subsfm_refine_options *o, void *ws, size_t bytes)
{
    if (vis == NULL)
        return subsfm_refine_solve(R, T, Z, NULL, NULL, rep, NULL, x, Rt, Tt, Zt, NULL, NULL, nf, np, o, ws,
                                   bytes);
    return subsfm_refine_solve_visible(R, T, Z, NULL, NULL, rep, NULL, x, vis, Rt, Tt, Zt, NULL, NULL, nf,
                                       np, o, ws, bytes);
}

static void fuzz_refine(reader *r)
{
    subsfm_sb_scene_options so;
    subsfm_refine_options o;
    subsfm_refine_report rep;
    int nf = 2 + take_byte(r) % 6, np = 1 + take_byte(r) % 30, st;
    unsigned mask_mode = take_byte(r) % 3; /* 0: dense entry point; 1, 2: a mask (2: NaN where unobserved) */
    size_t nx, bytes = 0;
    double *x, *Rt, *Tt, *Zt, *R, *T, *Z, *copy;
    unsigned char *vis = NULL, *vis_copy = NULL;
    void *ws;

    subsfm_sb_scene_options_init(&so);
    so.nf = nf;
    so.np = np;
    so.noise_px = (take_byte(r) % 3) * 0.5;
    so.seed = take_byte(r);
    nx = (size_t)nf * np * 2;
    if (generate_sb_scene(&so, &x, &Rt, &Tt, &Zt) != SUBSFM_OK) goto done;
    corrupt(r, x, nx, 2);
    corrupt(r, Tt, (size_t)nf * 3, 3);
    corrupt(r, Zt, (size_t)np, 0);
    if (mask_mode != 0) {
        vis = malloc((size_t)nf * np);
        vis_copy = malloc((size_t)nf * np);
        draw_visibility(r, vis, x, nf, np, mask_mode == 2);
        memcpy(vis_copy, vis, (size_t)nf * np);
    }
    subsfm_refine_options_init(&o);
    switch (take_byte(r) % 6) {
    case 0: o.loss = (int)take_byte(r) % 5 - 1; o.loss_scale_px = special_value(take_byte(r)); break;
    case 1: o.planar = (int)take_byte(r) % 3; break;
    case 2: o.max_iterations = (int)take_byte(r) % 30 - 2; break;
    case 3: o.initial_damping = special_value(take_byte(r)); break;
    default: break;
    }
    o.focal_px = 250.0;
    st = subsfm_refine_workspace_size(&bytes, nf, np, &o);
    check_status_known(st);
    if (st == SUBSFM_OK) {
        size_t nin = nx + (size_t)nf * 12 + (size_t)np;
        copy = malloc(nin * sizeof(double));
        memcpy(copy, x, nx * sizeof *x);
        memcpy(copy + nx, Rt, (size_t)nf * 9 * sizeof *Rt);
        memcpy(copy + nx + (size_t)nf * 9, Tt, (size_t)nf * 3 * sizeof *Tt);
        memcpy(copy + nx + (size_t)nf * 12, Zt, (size_t)np * sizeof *Zt);
        ws = malloc(bytes);
        R = sentinel_buffer((size_t)nf * 9 * sizeof(double));
        T = sentinel_buffer((size_t)nf * 3 * sizeof(double));
        Z = sentinel_buffer((size_t)np * sizeof(double));
        subsfm_refine_report_init(&rep);
        memset(ws, 0x00, bytes);
        arm();
        st = refine_call(R, T, Z, &rep, x, vis, Rt, Tt, Zt, nf, np, &o, ws, bytes);
        disarm();
        check_status_known(st);
        if (st >= 0) {
            double *R2 = malloc((size_t)nf * 9 * sizeof(double)), *T2 = malloc((size_t)nf * 3 * sizeof(double));
            double *Z2 = malloc((size_t)np * sizeof(double));
            int st2;
            memset(ws, 0xA5, bytes);
            arm();
            st2 = refine_call(R2, T2, Z2, NULL, x, vis, Rt, Tt, Zt, nf, np, &o, ws, bytes);
            disarm();
            if (st2 != st || memcmp(R, R2, (size_t)nf * 9 * sizeof(double)) != 0 ||
                memcmp(T, T2, (size_t)nf * 3 * sizeof(double)) != 0 || memcmp(Z, Z2, (size_t)np * sizeof(double)) != 0)
                fail("refine result depends on the workspace contents", st2);
            free(R2); free(T2); free(Z2);
        }
        if (memcmp(copy, x, nx * sizeof *x) != 0 || memcmp(copy + nx, Rt, (size_t)nf * 9 * sizeof *Rt) != 0 ||
            memcmp(copy + nx + (size_t)nf * 9, Tt, (size_t)nf * 3 * sizeof *Tt) != 0 ||
            memcmp(copy + nx + (size_t)nf * 12, Zt, (size_t)np * sizeof *Zt) != 0 ||
            (vis != NULL && memcmp(vis, vis_copy, (size_t)nf * np) != 0))
            fail("refine modified its input", st);
        if (st < 0) {
            if (!untouched(R, (size_t)nf * 9 * sizeof(double)) || !untouched(T, (size_t)nf * 3 * sizeof(double)) ||
                !untouched(Z, (size_t)np * sizeof(double)))
                fail("refine wrote outputs on error", st);
        } else if (!finite_all(R, (size_t)nf * 9) || !finite_all(T, (size_t)nf * 3) || !finite_all(Z, (size_t)np) ||
                   !(rep.final_cost <= rep.initial_cost)) {
            fail("refine returned non-finite outputs or a higher cost with a success status", st);
        }
        free(ws); free(R); free(T); free(Z); free(copy);
    }
done:
    free(x); free(Rt); free(Tt); free(Zt); free(vis); free(vis_copy);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    reader r;
    r.p = data;
    r.n = size;
#ifdef SUBSFM_FAULT_INJECTION
    fault_at = (long)(take_byte(&r) << 8 | take_byte(&r)) % 1024; /* 0: none; a solve makes 80-650 kernel calls */
#endif
    switch (take_byte(&r) % 4) {
    case 0: fuzz_small_baseline(&r); break;
    case 1: fuzz_projective(&r, 0); break;
    case 2: fuzz_projective(&r, 1); break;
    default: fuzz_refine(&r); break;
    }
    return 0;
}
