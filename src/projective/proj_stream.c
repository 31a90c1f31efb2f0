/* proj_stream.c - the recursive algorithm of paper 001, section 4: frames
 * arrive one at a time; the depths of the latest `window` frames are updated
 * from the current reconstruction, then the reconstruction from all frames.
 * The state (header, frames, depths, reconstruction, scratch) lives in one
 * caller buffer; it holds offsets, never pointers, so it may be copied. */
#include "projective/proj.h"
#include "core/linalg.h"
#include <limits.h>
#include <math.h>
#include <string.h>

#define STREAM_MAGIC 0x53465053u /* "SFPS" */
#define STREAM_LAYOUT_VERSION 4u

typedef struct stream_header {
    uint32_t magic;
    uint32_t layout_version;
    uint64_t state_bytes;     /* bytes the layout needs for (n, capacity) */
    uint64_t eig_lwork;       /* doubles of eigensolver workspace in the layout */
    uint64_t eig_liwork;      /* its ints */
    int32_t n, capacity, window, iterations_per_frame, depths, frames, last_iterations, pad;
    double proximity, sigma4, sigma_hat, depth_change;
    uint64_t checksum;        /* FNV-1a of every field above */
} stream_header;

typedef struct stream_layout {
    stream_header *h;
    double *u;        /* capacity x n x 2 frames */
    double *B;        /* capacity x (n x 3) orthonormal image bases */
    double *lam;      /* capacity x n depths the recursion keeps */
    double *lam_out;  /* capacity x n depths of the result (frames outside the window re-estimated) */
    double *E;        /* n x 4 reconstruction */
    double *P;        /* capacity x 12 cameras */
    double *trace;    /* capacity x 2: proximity and sigma-hat after frame i (i >= 1) */
    double *mu;       /* capacity: smallest eigenvalue of each frame's last depth update */
    double *mu_out;   /* capacity: the same for the result's re-estimated frames */
    /* scratch */
    double *lam_new, *lam_prev, *lam_eval, *E_new, *P_new, *Wt, *mu_new, *mu_out_new;
    int *idx;
    sf_proj_depth_scratch ds;
    sf_proj_gram gram;
} stream_layout;

/* The eigensolver's workspace depends on the Gram matrix's size min(n, 3k):
 * the largest over every frame count the stream will see (queried once, by
 * the size query and init; the state records it). The query's answer grows
 * with the size, so the largest size is the one to ask about. */
static subsfm_status stream_eig_lwork(size_t *lwork, size_t *liwork, int n, int cap)
{
    int kmax = n < 3 * cap ? n : 3 * cap;
    return sf_sym_eig_top_lwork(kmax, lwork, liwork);
}

static void stream_layout_compute(sf_arena *a, stream_layout *L, int n, int cap, size_t lwork,
                                  size_t liwork)
{
    size_t cn = sf_size_mul((size_t)cap, (size_t)n, &a->overflow); /* can exceed a 32-bit size_t */
    int kmax = n < 3 * cap ? n : 3 * cap;
    L->h = (stream_header *)sf_arena_bytes(a, 1, sizeof(stream_header));
    L->u = sf_arena_doubles(a, sf_size_mul(cn, 2, &a->overflow));
    L->B = sf_arena_doubles(a, sf_size_mul(cn, 3, &a->overflow));
    L->lam = sf_arena_doubles(a, cn);
    L->lam_out = sf_arena_doubles(a, cn);
    L->E = sf_arena_doubles(a, (size_t)n * 4);
    L->P = sf_arena_doubles(a, (size_t)cap * 12);
    L->trace = sf_arena_doubles(a, (size_t)cap * 2);
    L->mu = sf_arena_doubles(a, (size_t)cap);
    L->mu_out = sf_arena_doubles(a, (size_t)cap);
    L->lam_new = sf_arena_doubles(a, cn);
    L->lam_prev = sf_arena_doubles(a, cn);
    L->lam_eval = sf_arena_doubles(a, cn);
    L->E_new = sf_arena_doubles(a, (size_t)n * 4);
    L->P_new = sf_arena_doubles(a, (size_t)cap * 12);
    L->Wt = sf_arena_doubles(a, sf_size_mul(cn, 3, &a->overflow));
    L->mu_new = sf_arena_doubles(a, (size_t)cap);
    L->mu_out_new = sf_arena_doubles(a, (size_t)cap);
    L->idx = sf_arena_ints(a, (size_t)n);
    sf_proj_depth_layout(a, &L->ds, n);
    L->gram.lwork = lwork;
    L->gram.liwork = liwork;
    L->gram.G = sf_arena_doubles(a, sf_size_mul((size_t)kmax, (size_t)kmax, &a->overflow));
    L->gram.ev = sf_arena_doubles(a, 5);
    L->gram.Z = sf_arena_doubles(a, sf_size_mul((size_t)kmax, 5, &a->overflow));
    L->gram.C = sf_arena_doubles(a, sf_size_mul((size_t)cap, 12, &a->overflow));
    L->gram.work = sf_arena_doubles(a, lwork);
    L->gram.iwork = sf_arena_ints(a, liwork);
    L->gram.isuppz = sf_arena_ints(a, 10);
    L->gram.Q = L->gram.Y = L->gram.Zb = L->gram.X = NULL; /* no block iteration */
}

static uint64_t header_checksum(const stream_header *h)
{
    const unsigned char *p = (const unsigned char *)h;
    size_t k, len = offsetof(stream_header, checksum);
    uint64_t x = 1469598103934665603ull;
    for (k = 0; k < len; ++k) { x ^= p[k]; x *= 1099511628211ull; }
    return x;
}

void subsfm_proj_stream_options_init(subsfm_proj_stream_options *opts)
{
    if (opts == NULL) return;
    opts->struct_size = sizeof(*opts);
    opts->window = 10;
    opts->iterations_per_frame = 1;
    opts->depths = SUBSFM_PROJ_DEPTHS_BALANCED;
}

static subsfm_status stream_sizes_ok(int n, int cap)
{
    if (n < 6 || cap < 2) return SUBSFM_ERR_BAD_SIZE;
    if ((double)n * 12.0 > (double)INT_MAX || 3.0 * cap > (double)INT_MAX / 2) return SUBSFM_ERR_BAD_SIZE;
    if (!sf_proj_gram_size_ok(n, 3 * cap)) return SUBSFM_ERR_BAD_SIZE;
    return SUBSFM_OK;
}

subsfm_status subsfm_proj_stream_state_size(size_t *bytes, int n, int capacity)
{
    sf_arena a;
    stream_layout L;
    subsfm_status st;
    size_t lw = 0, liw = 0;
    if (bytes == NULL) return SUBSFM_ERR_NULL_POINTER;
    if ((st = stream_sizes_ok(n, capacity)) != SUBSFM_OK) return st;
    if ((st = stream_eig_lwork(&lw, &liw, n, capacity)) != SUBSFM_OK) return st;
    sf_arena_measure(&a);
    stream_layout_compute(&a, &L, n, capacity, lw, liw);
    if (sf_arena_total(&a) == SIZE_MAX) return SUBSFM_ERR_SIZE_OVERFLOW;
    *bytes = sf_arena_total(&a);
    return SUBSFM_OK;
}

subsfm_status subsfm_proj_stream_init(void *state, size_t state_size, int n, int capacity,
                                      const subsfm_proj_stream_options *opts)
{
    subsfm_proj_stream_options o;
    size_t need = 0, lw = 0, liw = 0;
    sf_arena a;
    stream_layout L;
    subsfm_status st;
    if (state == NULL) return SUBSFM_ERR_NULL_POINTER;
    subsfm_proj_stream_options_init(&o);
    if (opts != NULL) {
        if (opts->struct_size != sizeof(*opts)) return SUBSFM_ERR_BAD_STRUCT_SIZE;
        o = *opts;
    }
    if (o.window < 1 || o.iterations_per_frame < 1 || o.depths < SUBSFM_PROJ_DEPTHS_BALANCED ||
        o.depths > SUBSFM_PROJ_DEPTHS_KINETIC)
        return SUBSFM_ERR_BAD_OPTION;
    if ((st = subsfm_proj_stream_state_size(&need, n, capacity)) != SUBSFM_OK) return st;
    if ((st = sf_workspace_check(state, state_size, need)) != SUBSFM_OK) return st;
    if ((st = stream_eig_lwork(&lw, &liw, n, capacity)) != SUBSFM_OK) return st;
    sf_arena_init(&a, state, state_size);
    stream_layout_compute(&a, &L, n, capacity, lw, liw);
    /* every byte of the layout zero: scratch at rest stays zero (add_frame
     * scrubs what it wrote), so that states compare byte for byte */
    memset(state, 0, need);
    L.h->eig_lwork = lw;
    L.h->eig_liwork = liw;
    L.h->magic = STREAM_MAGIC;
    L.h->layout_version = STREAM_LAYOUT_VERSION;
    L.h->state_bytes = need;
    L.h->n = n;
    L.h->capacity = capacity;
    L.h->window = o.window;
    L.h->iterations_per_frame = o.iterations_per_frame;
    L.h->depths = o.depths;
    L.h->frames = 0;
    L.h->checksum = header_checksum(L.h);
    return SUBSFM_OK;
}

/* The layout of a state that passes the header checks, or SUBSFM_ERR_BAD_STATE. */
static subsfm_status open_state(stream_layout *L, const void *state)
{
    const stream_header *h = (const stream_header *)state;
    sf_arena a;
    if (state == NULL) return SUBSFM_ERR_NULL_POINTER;
    if (((uintptr_t)state % SUBSFM_WORKSPACE_ALIGNMENT) != 0) return SUBSFM_ERR_BAD_STATE;
    if (h->magic != STREAM_MAGIC || h->layout_version != STREAM_LAYOUT_VERSION ||
        h->checksum != header_checksum(h))
        return SUBSFM_ERR_BAD_STATE;
    if (stream_sizes_ok(h->n, h->capacity) != SUBSFM_OK || h->frames < 0 || h->frames > h->capacity ||
        h->window < 1 || h->iterations_per_frame < 1 || h->depths < SUBSFM_PROJ_DEPTHS_BALANCED ||
        h->depths > SUBSFM_PROJ_DEPTHS_KINETIC)
        return SUBSFM_ERR_BAD_STATE;
    if (h->eig_lwork < 1 || h->eig_lwork > (uint64_t)INT_MAX || h->eig_liwork < 1 ||
        h->eig_liwork > (uint64_t)INT_MAX)
        return SUBSFM_ERR_BAD_STATE;
    /* the layout the header describes must be the one its sizes give */
    sf_arena_measure(&a);
    stream_layout_compute(&a, L, h->n, h->capacity, (size_t)h->eig_lwork, (size_t)h->eig_liwork);
    if (sf_arena_total(&a) != h->state_bytes) return SUBSFM_ERR_BAD_STATE;
    sf_arena_init(&a, (void *)(uintptr_t)state, (size_t)h->state_bytes);
    stream_layout_compute(&a, L, h->n, h->capacity, (size_t)h->eig_lwork, (size_t)h->eig_liwork);
    return a.exhausted ? SUBSFM_ERR_BAD_STATE : SUBSFM_OK;
}

subsfm_status subsfm_proj_stream_frames(int *frames, const void *state)
{
    stream_layout L;
    subsfm_status st;
    if (frames == NULL) return SUBSFM_ERR_NULL_POINTER;
    if ((st = open_state(&L, state)) != SUBSFM_OK) return st;
    *frames = L.h->frames;
    return SUBSFM_OK;
}

/* Reconstruction (26)-(32) from the depths lam_new of k frames into E_new. */
static subsfm_status stream_reconstruct(const stream_layout *L, int k, int n, double *sig4, double *sig5)
{
    int i;
    subsfm_status st;
    for (i = 0; i < k; ++i) {
        st = sf_proj_image_basis(L->Wt + (size_t)i * 3 * n, L->u + (size_t)i * n * 2,
                                 L->lam_new + (size_t)i * n, n);
        if (st != SUBSFM_OK) return st;
    }
    st = sf_proj_leading_subspace(L->E_new, sig4, sig5, L->Wt, n, 3 * k, &L->gram);
    if (st != SUBSFM_OK) return st;
    *sig4 /= k;
    *sig5 /= k;
    return SUBSFM_OK;
}

static int frame_equals_all_held(const stream_layout *L, int k, int n)
{
    int i;
    for (i = 0; i < k; ++i)
        if (memcmp(L->u + (size_t)i * n * 2, L->u + (size_t)k * n * 2, sizeof(double) * (size_t)n * 2) != 0)
            return 0;
    return 1;
}

/* Zeroes every scratch byte add_frame may have written for a new frame k (and,
 * when the frame was not committed, its free slot), so that the state's
 * bytes at rest depend only on the frames committed: a failed call leaves
 * the state byte-identical (init zeroes the whole buffer). */
static void scrub_scratch(const stream_layout *L, int k, int committed)
{
    const stream_header *h = L->h;
    size_t n = (size_t)h->n, kn = (size_t)(k + 1) * n, c = (size_t)3 * (k + 1);
    size_t kg = n < c ? n : c;
    if (!committed) {
        memset(L->u + (size_t)k * n * 2, 0, sizeof(double) * n * 2);
        memset(L->B + (size_t)k * n * 3, 0, sizeof(double) * n * 3);
    }
    memset(L->lam_new, 0, sizeof(double) * kn);
    memset(L->lam_prev, 0, sizeof(double) * kn);
    memset(L->lam_eval, 0, sizeof(double) * kn);
    memset(L->E_new, 0, sizeof(double) * n * 4);
    memset(L->P_new, 0, sizeof(double) * (size_t)(k + 1) * 12);
    memset(L->Wt, 0, sizeof(double) * kn * 3);
    memset(L->mu_new, 0, sizeof(double) * (size_t)(k + 1));
    memset(L->mu_out_new, 0, sizeof(double) * (size_t)(k + 1));
    memset(L->idx, 0, sizeof(int) * n);
    memset(L->ds.G, 0, sizeof(double) * n * 12);
    memset(L->ds.h, 0, sizeof(double) * n);
    memset(L->ds.v, 0, sizeof(double) * n * 3);
    memset(L->ds.dlr.M, 0, sizeof(double) * 144);
    memset(L->ds.dlr.ev, 0, sizeof(double) * 12);
    memset(L->ds.dlr.work, 0, sizeof(double) * L->ds.dlr.lwork);
    memset(L->gram.G, 0, sizeof(double) * kg * kg);
    memset(L->gram.ev, 0, sizeof(double) * 5);
    memset(L->gram.Z, 0, sizeof(double) * kg * 5);
    memset(L->gram.C, 0, sizeof(double) * 4 * c);
    memset(L->gram.work, 0, sizeof(double) * L->gram.lwork);
    memset(L->gram.iwork, 0, sizeof(int) * L->gram.liwork);
    memset(L->gram.isuppz, 0, sizeof(int) * 10);
}

/* The recursion's steps for the new frame k >= 1 (held in slot k), on the
 * scratch copies lam_new, mu_new; nothing committed. */
static subsfm_status recursion_step(const stream_layout *L, int k, double *sig4, double *sig5,
                                    double *change)
{
    const stream_header *h = L->h;
    int n = h->n, i, it;
    size_t kn = (size_t)(k + 1) * n;
    subsfm_status st;
    memcpy(L->lam_new, L->lam, sizeof(double) * (size_t)k * n);
    memcpy(L->mu_new, L->mu, sizeof(double) * (size_t)k);
    if (k == 1) {
        /* step 1: q = 1 for the first two images */
        for (i = 0; i < n; ++i) L->lam_new[(size_t)n + i] = 1.0;
        L->mu_new[0] = L->mu_new[1] = 0.0;
    } else {
        /* steps 5-6: the new image's depths from the current reconstruction,
         * from the previous image's depths */
        L->mu_new[k] = L->mu_new[k - 1];
        st = sf_proj_depth_update_warm(L->lam_new + (size_t)k * n, L->mu_new + k, L->lam_new + (size_t)(k - 1) * n,
                                       L->B + (size_t)k * n * 3, L->E, n, &L->ds);
        if (st != SUBSFM_OK) return st;
        if ((st = sf_proj_fix_gauge(L->lam_new, k + 1, n, h->depths)) != SUBSFM_OK) return st;
    }
    for (it = 0; it < h->iterations_per_frame; ++it) {
        int lo = (k + 1) - h->window;
        if (lo < 0) lo = 0;
        /* steps 2-4 with every frame held */
        if ((st = stream_reconstruct(L, k + 1, n, sig4, sig5)) != SUBSFM_OK) return st;
        if (!(*sig4 > SF_PROJ_RANK_TOL)) return SUBSFM_ERR_DEGENERATE;
        /* step 6 over the window of the latest frames */
        memcpy(L->lam_prev, L->lam_new, sizeof(double) * kn);
        for (i = lo; i <= k; ++i) {
            st = sf_proj_depth_update_warm(L->lam_new + (size_t)i * n, L->mu_new + i, L->lam_prev + (size_t)i * n,
                                           L->B + (size_t)i * n * 3, L->E_new, n, &L->ds);
            if (st != SUBSFM_OK) return st;
        }
        if ((st = sf_proj_fix_gauge(L->lam_new, k + 1, n, h->depths)) != SUBSFM_OK) return st;
        *change = sf_proj_relative_change(L->lam_new, L->lam_prev, kn);
    }
    if (!sf_all_finite(L->lam_new, kn)) return SUBSFM_ERR_NO_CONVERGENCE;
    return SUBSFM_OK;
}

/* The result follows section 5.1: depths of every image from the current
 * reconstruction (step 6), then cameras and sigma-hat. The window's depths
 * are already that; the frozen frames outside it are re-estimated for the
 * result only (the recursion keeps its own), into lam_eval, mu_out_new. */
static subsfm_status result_step(const stream_layout *L, int k, double *sse)
{
    const stream_header *h = L->h;
    int n = h->n, i, j;
    size_t kn = (size_t)(k + 1) * n;
    subsfm_status st;
    memcpy(L->lam_eval, L->lam_new, sizeof(double) * kn);
    memcpy(L->mu_out_new, L->mu_out, sizeof(double) * (size_t)(k + 1));
    for (i = 0; i + h->window <= k; ++i) {
        double *li = L->lam_eval + (size_t)i * n, norm_keep = 0.0, norm_new = 0.0;
        for (j = 0; j < n; ++j) norm_keep += li[j] * li[j];
        /* first time out of the window: start from the recursion's eigenvalue */
        if (i + h->window == k) L->mu_out_new[i] = L->mu_new[i];
        st = sf_proj_depth_update_warm(li, L->mu_out_new + i, L->lam_new + (size_t)i * n, L->B + (size_t)i * n * 3,
                                       L->E_new, n, &L->ds);
        if (st != SUBSFM_OK) return st;
        /* keep the image's scale, so that frames keep comparable cameras */
        for (j = 0; j < n; ++j) norm_new += li[j] * li[j];
        for (j = 0; j < n; ++j) li[j] *= sqrt(norm_keep / norm_new);
    }
    return sf_proj_cameras(L->P_new, sse, L->u, L->lam_eval, L->E_new, k + 1, n);
}

/* Everything after the argument checks; commits on success only. */
static subsfm_status add_frame_steps(const stream_layout *L, const double *u)
{
    stream_header *h = L->h;
    int n = h->n, k = h->frames, j; /* k: index of the new frame; slots >= frames are free */
    size_t kn = (size_t)(k + 1) * n;
    double sig4 = 0.0, sig5 = 0.0, sse = 0.0, change = 0.0;
    subsfm_status st;
    memcpy(L->u + (size_t)k * n * 2, u, sizeof(double) * (size_t)n * 2);
    /* two tracks are duplicates when they agree in every frame held: once
     * the first frame's points are distinct no later frame can make two
     * tracks equal, so only the first frame is checked (the check sorted
     * all k frames' tracks at every frame before) */
    if (k == 0 && sf_proj_has_duplicates(L->u, 1, n, L->idx)) return SUBSFM_ERR_DUPLICATE_POINTS;
    if ((st = sf_proj_image_basis(L->B + (size_t)k * n * 3, u, NULL, n)) != SUBSFM_OK) return st;
    if (k == 0) {
        for (j = 0; j < n; ++j) L->lam[j] = 1.0;
        h->frames = 1;
        h->checksum = header_checksum(h);
        return SUBSFM_OK;
    }
    if (frame_equals_all_held(L, k, n)) return SUBSFM_ERR_NO_MOTION;
    if ((st = recursion_step(L, k, &sig4, &sig5, &change)) != SUBSFM_OK) return st;
    if ((st = result_step(L, k, &sse)) != SUBSFM_OK) return st;
    /* commit */
    memcpy(L->lam, L->lam_new, sizeof(double) * kn);
    memcpy(L->mu, L->mu_new, sizeof(double) * (size_t)(k + 1));
    memcpy(L->lam_out, L->lam_eval, sizeof(double) * kn);
    memcpy(L->mu_out, L->mu_out_new, sizeof(double) * (size_t)(k + 1));
    memcpy(L->E, L->E_new, sizeof(double) * (size_t)n * 4);
    memcpy(L->P, L->P_new, sizeof(double) * (size_t)(k + 1) * 12);
    h->frames = k + 1;
    h->last_iterations = h->iterations_per_frame;
    h->proximity = sig5;
    h->sigma4 = sig4;
    h->sigma_hat = sf_proj_sigma_hat(sse, k + 1, n);
    h->depth_change = change;
    L->trace[2 * k] = sig5;
    L->trace[2 * k + 1] = h->sigma_hat;
    h->checksum = header_checksum(h);
    return SUBSFM_OK;
}

subsfm_status subsfm_proj_stream_add_frame(void *state, const double *u, int n)
{
    stream_layout L;
    subsfm_status st;
    int k;
    if (u == NULL) return SUBSFM_ERR_NULL_POINTER;
    if ((st = open_state(&L, state)) != SUBSFM_OK) return st;
    if (n != L.h->n) return SUBSFM_ERR_BAD_SIZE;
    if (L.h->frames >= L.h->capacity) return SUBSFM_ERR_STREAM_FULL;
    if (!sf_all_finite(u, (size_t)n * 2)) return SUBSFM_ERR_NONFINITE;
    k = L.h->frames;
    st = add_frame_steps(&L, u);
    scrub_scratch(&L, k, st == SUBSFM_OK);
    return st;
}

subsfm_status subsfm_proj_stream_result(double *P, double *X, double *depths, subsfm_proj_info *info,
                                        const void *state)
{
    stream_layout L;
    subsfm_status st;
    int k, n, c, j;
    if ((st = open_state(&L, state)) != SUBSFM_OK) return st;
    if (info != NULL && info->struct_size != sizeof(*info) && info->struct_size != offsetof(subsfm_proj_info, inliers))
        return SUBSFM_ERR_BAD_STRUCT_SIZE;
    k = L.h->frames;
    n = L.h->n;
    if (k < 2) return SUBSFM_ERR_STREAM_TOO_SHORT;
    if (P) memcpy(P, L.P, sizeof(double) * (size_t)k * 12);
    if (X)
        for (c = 0; c < 4; ++c)
            for (j = 0; j < n; ++j) X[(size_t)c * n + j] = L.E[(size_t)c * n + j];
    if (depths) memcpy(depths, L.lam_out, sizeof(double) * (size_t)k * n);
    if (info) {
        info->iterations = L.h->last_iterations;
        info->converged = 0;
        info->proximity = L.h->proximity;
        info->proximity_ratio = L.h->proximity / L.h->sigma4;
        info->sigma4 = L.h->sigma4;
        info->sigma_hat = L.h->sigma_hat;
        info->depth_change = L.h->depth_change;
        if (info->struct_size == sizeof(*info)) info->inliers = n;
    }
    return SUBSFM_OK;
}

subsfm_status subsfm_proj_stream_history(double *proximity, double *sigma_hat, const void *state)
{
    stream_layout L;
    subsfm_status st;
    int i;
    if ((st = open_state(&L, state)) != SUBSFM_OK) return st;
    if (L.h->frames < 2) return SUBSFM_ERR_STREAM_TOO_SHORT;
    for (i = 1; i < L.h->frames; ++i) {
        if (proximity) proximity[i - 1] = L.trace[2 * i];
        if (sigma_hat) sigma_hat[i - 1] = L.trace[2 * i + 1];
    }
    return SUBSFM_OK;
}
