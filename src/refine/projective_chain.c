/* projective_chain.c - the library's chain for incomplete tracks (issue 13):
 * subsfm_proj_reconstruct_visible(), from the tracks alone to the
 * re-projection optimum of every track seen in >= 2 images.
 *
 * Stages (docs/projective.md, "The whole dinosaur", measures each):
 * 1. start: the masked factorization (subsfm_proj_solve_visible) of the
 *    tracks seen in >= 3 images (all tracks when some image would keep fewer
 *    than 6 of them), CHAIN_FACTOR_ITERATIONS iterations: the 2-view tracks
 *    are loosely constrained by its objective and spoil its cameras;
 * 2. every track triangulated optimally with those cameras
 *    (subsfm_proj_triangulate_visible);
 * 3. a robust refinement of cameras and points, Cauchy's loss at the scale
 *    c = 2.0256 times the median observation error (Cauchy's 95%-efficiency
 *    constant 2.3849 sigma, sigma = median / 1.1774, the median of the
 *    Rayleigh distribution of a 2-D Gaussian error), then the optimal
 *    triangulation again: the tracker's gross mismatches no longer bend the
 *    cameras;
 * 4. rounds of least-squares refinement, each followed by the optimal
 *    triangulation (a track's point changes only when its own cost falls),
 *    until the total cost falls by less than CHAIN_MIN_DECREASE in
 *    CHAIN_STALL_ROUNDS rounds in a row (at most CHAIN_MAX_ROUNDS). Each
 *    round refines in another gauge: the refinement holds its image 0 fixed
 *    and steps in tangent bases of the current points and cameras, and from
 *    a point where one gauge's steps stall (a flat, curved valley: step
 *    sizes of 1e-12) another gauge's do not; so round r puts image g_r first
 *    (g_r = floor(m frac(r phi)), phi the golden ratio: gauge images spread
 *    over the sequence) and maps the reconstruction to the projective frame
 *    in which the unit points have the identity as second-moment matrix. */
#include "projective.h"
#include "core/linalg.h"
#include <math.h>
#include <string.h>

#define CHAIN_FACTOR_ITERATIONS 100
#define CHAIN_REFINE_ITERATIONS 500
#define CHAIN_MAX_ROUNDS 12
#define CHAIN_STALL_ROUNDS 2
#define CHAIN_MIN_DECREASE 1e-6
#define CHAIN_FACTOR_MIN_VIEWS 3
#define CHAIN_MIN_POINTS_PER_IMAGE 6
#define CAUCHY_SCALE_PER_MEDIAN 2.0256

typedef struct chain_layout {
    unsigned char *vis_f; /* [m][n]: the factorization's mask */
    unsigned char *vis_r; /* [m][n]: the mask with the images rolled */
    double *u_r;          /* [m][n][2]: the tracks with the images rolled */
    double *P, *P_r, *P_o;/* [m][12] */
    double *X, *X_o;      /* [4][n] */
    double *err;          /* [n_obs]: observation errors, for the median */
    double *eig;          /* the 4 x 4 eigen-solver's work */
    size_t lwork;
    void *stage;          /* the largest stage's workspace */
    size_t stage_bytes;
} chain_layout;

static size_t max_size(size_t a, size_t b) { return a > b ? a : b; }

/* The stages' workspace sizes (the refinement's for this mask). */
static subsfm_status stage_bytes(size_t *bytes, const unsigned char *visible, int m, int n)
{
    subsfm_proj_options po;
    subsfm_refine_options ro;
    size_t a = 0, b = 0, c = 0;
    subsfm_status st;
    subsfm_proj_options_init(&po);
    po.max_iterations = CHAIN_FACTOR_ITERATIONS;
    subsfm_refine_options_init(&ro);
    ro.loss = SUBSFM_LOSS_CAUCHY;
    st = subsfm_proj_visible_workspace_size(&a, m, n, &po);
    if (st != SUBSFM_OK) return st;
    st = subsfm_refine_projective_visible_workspace_size(&b, visible, m, n, &ro);
    if (st != SUBSFM_OK) return st;
    st = subsfm_proj_triangulate_workspace_size(&c, m, n);
    if (st != SUBSFM_OK) return st;
    *bytes = max_size(a, max_size(b, c));
    return SUBSFM_OK;
}

static void chain_layout_compute(sf_arena *a, chain_layout *L, int m, int n, size_t n_obs, size_t stage)
{
    size_t mn = sf_size_mul((size_t)m, (size_t)n, &a->overflow);
    L->vis_f = (unsigned char *)sf_arena_bytes(a, mn, 1);
    L->vis_r = (unsigned char *)sf_arena_bytes(a, mn, 1);
    L->u_r = sf_arena_doubles(a, sf_size_mul(mn, 2, &a->overflow));
    L->P = sf_arena_doubles(a, (size_t)m * 12);
    L->P_r = sf_arena_doubles(a, (size_t)m * 12);
    L->P_o = sf_arena_doubles(a, (size_t)m * 12);
    L->X = sf_arena_doubles(a, sf_size_mul((size_t)n, 4, &a->overflow));
    L->X_o = sf_arena_doubles(a, sf_size_mul((size_t)n, 4, &a->overflow));
    L->err = sf_arena_doubles(a, n_obs > 0 ? n_obs : 1);
    if (sf_sym_eig_lwork('V', 4, &L->lwork) != SUBSFM_OK) a->overflow = 1;
    L->eig = sf_arena_doubles(a, L->lwork);
    L->stage = sf_arena_bytes(a, stage, 1);
    L->stage_bytes = stage;
}

static size_t observed(const unsigned char *visible, int m, int n)
{
    size_t k, c = 0, mn = (size_t)m * n;
    if (visible == NULL) return mn;
    for (k = 0; k < mn; ++k) c += visible[k];
    return c;
}

subsfm_status subsfm_proj_reconstruct_visible_workspace_size(size_t *bytes, const unsigned char *visible,
                                                             int m, int n)
{
    sf_arena a;
    chain_layout L;
    size_t stage = 0, k;
    subsfm_status st;
    if (bytes == NULL) return SUBSFM_ERR_NULL_POINTER;
    if (visible != NULL && m > 0 && n > 0)
        for (k = 0; k < (size_t)m * n; ++k)
            if (visible[k] > 1) return SUBSFM_ERR_BAD_OPTION;
    st = stage_bytes(&stage, visible, m, n);
    if (st != SUBSFM_OK) return st;
    sf_arena_measure(&a);
    chain_layout_compute(&a, &L, m, n, observed(visible, m, n), stage);
    if (a.overflow) return SUBSFM_ERR_SIZE_OVERFLOW;
    *bytes = sf_arena_total(&a);
    return SUBSFM_OK;
}

/* The factorization's mask: the tracks seen in >= 3 images, unless an image
 * would keep fewer than 6 of them (then every entry). */
static void factorization_mask(unsigned char *vf, const unsigned char *visible, int m, int n)
{
    int i, j;
    for (j = 0; j < n; ++j) {
        int seen = 0;
        for (i = 0; i < m; ++i) seen += visible[(size_t)i * n + j];
        for (i = 0; i < m; ++i)
            vf[(size_t)i * n + j] = (unsigned char)(visible[(size_t)i * n + j] && seen >= CHAIN_FACTOR_MIN_VIEWS);
    }
    for (i = 0; i < m; ++i) {
        int kept = 0;
        for (j = 0; j < n; ++j) kept += vf[(size_t)i * n + j];
        if (kept < CHAIN_MIN_POINTS_PER_IMAGE) {
            memcpy(vf, visible, (size_t)m * n);
            return;
        }
    }
}

/* The observation errors |pi(P_i X_j) - u_ij| into err (n_obs), returning
 * their sum of squares (INFINITY when a projection is at infinity). */
static double observation_errors(double *err, const double *u, const unsigned char *vis, const double *P,
                                 const double *X, int m, int n)
{
    double sum = 0.0;
    size_t k = 0;
    int i, j, r;
    for (i = 0; i < m; ++i)
        for (j = 0; j < n; ++j) {
            const size_t e = (size_t)i * n + j;
            double y[3], ex, ey;
            if (!vis[e]) continue;
            for (r = 0; r < 3; ++r)
                y[r] = P[12 * i + 4 * r] * X[j] + P[12 * i + 4 * r + 1] * X[(size_t)n + j] +
                       P[12 * i + 4 * r + 2] * X[2 * (size_t)n + j] + P[12 * i + 4 * r + 3] * X[3 * (size_t)n + j];
            if (!(y[2] != 0.0)) return INFINITY;
            ex = y[0] / y[2] - u[2 * e];
            ey = y[1] / y[2] - u[2 * e + 1];
            err[k++] = sqrt(ex * ex + ey * ey);
            sum += ex * ex + ey * ey;
        }
    return sum;
}

/* The median of v[0..count) (reordered), by Hoare's selection (no recursion). */
static double median_of(double *v, size_t count)
{
    size_t lo = 0, hi = count - 1, mid = count / 2;
    while (lo < hi) {
        const double pivot = v[lo + (hi - lo) / 2];
        size_t i = lo, j = hi;
        while (i <= j) {
            while (v[i] < pivot) ++i;
            while (v[j] > pivot) --j;
            if (i <= j) {
                const double t = v[i];
                v[i] = v[j];
                v[j] = t;
                ++i;
                if (j == 0) break;
                --j;
            }
        }
        if (mid <= j) hi = j;
        else if (mid >= i) lo = i;
        else break;
    }
    return v[mid];
}

/* The projective frame whitening the unit points: H = (sum_j x_j x_j^T)^(-1/2)
 * (x_j = X_j / |X_j|), X_j <- H x_j, P_i <- P_i H^-1, each block at unit norm. */
static subsfm_status whiten_frame(double *P, double *X, int m, int n, double *work, size_t lwork)
{
    double S[16] = { 0.0 }, w[4], H[16], Hi[16];
    int i, j, a, b, k;
    for (j = 0; j < n; ++j) {
        double x[4], l;
        for (a = 0; a < 4; ++a) x[a] = X[(size_t)a * n + j];
        l = sf_norm(x, 4);
        if (!(l > 0.0)) continue;
        for (a = 0; a < 4; ++a)
            for (b = 0; b < 4; ++b) S[4 * a + b] += x[a] * x[b] / (l * l);
    }
    if (sf_sym_eig('V', 4, S, 4, w, work, lwork) != SUBSFM_OK) return SUBSFM_ERR_LAPACK;
    if (!(w[0] > 1e-12 * w[3])) return SUBSFM_OK; /* the points span less than P^3: keep the frame */
    for (a = 0; a < 4; ++a)
        for (b = 0; b < 4; ++b) {
            H[4 * a + b] = Hi[4 * a + b] = 0.0;
            for (k = 0; k < 4; ++k) {
                H[4 * a + b] += S[a + 4 * k] * S[b + 4 * k] / sqrt(w[k]);
                Hi[4 * a + b] += S[a + 4 * k] * S[b + 4 * k] * sqrt(w[k]);
            }
        }
    for (j = 0; j < n; ++j) {
        double x[4], y[4];
        for (a = 0; a < 4; ++a) x[a] = X[(size_t)a * n + j];
        for (a = 0; a < 4; ++a) y[a] = H[4 * a] * x[0] + H[4 * a + 1] * x[1] + H[4 * a + 2] * x[2] + H[4 * a + 3] * x[3];
        if (sf_norm(y, 4) > 0.0)
            for (a = 0; a < 4; ++a) X[(size_t)a * n + j] = y[a] / sf_norm(y, 4);
    }
    for (i = 0; i < m; ++i) {
        double Q[12], l;
        for (a = 0; a < 3; ++a)
            for (b = 0; b < 4; ++b)
                Q[4 * a + b] = P[12 * i + 4 * a] * Hi[b] + P[12 * i + 4 * a + 1] * Hi[4 + b] +
                               P[12 * i + 4 * a + 2] * Hi[8 + b] + P[12 * i + 4 * a + 3] * Hi[12 + b];
        l = sf_norm(Q, 12);
        for (a = 0; a < 12; ++a) P[12 * i + a] = Q[a] / l;
    }
    return SUBSFM_OK;
}

/* Image g first: u_r, vis_r, P_r hold image (i + g) mod m at position i. */
static void roll_images(const chain_layout *L, const double *u, const unsigned char *vis, int m, int n, int g)
{
    int i;
    for (i = 0; i < m; ++i) {
        const int s = (i + g) % m;
        memcpy(L->u_r + 2 * (size_t)i * n, u + 2 * (size_t)s * n, 2 * (size_t)n * sizeof(double));
        memcpy(L->vis_r + (size_t)i * n, vis + (size_t)s * n, (size_t)n);
        memcpy(L->P_r + 12 * (size_t)i, L->P + 12 * (size_t)s, 12 * sizeof(double));
    }
}

/* One refinement of L->P, L->X with the images rolled by g (loss and scale
 * of ro), the result written back in the caller's order; counts[0], [1]
 * accumulate its iterations and accepted steps. */
static subsfm_status refine_in_gauge(const chain_layout *L, int counts[2], const double *u, const unsigned char *vis,
                                     int m, int n, int g, const subsfm_refine_options *ro)
{
    subsfm_refine_report rep;
    subsfm_status st;
    int i;
    roll_images(L, u, vis, m, n, g);
    subsfm_refine_report_init(&rep);
    st = subsfm_refine_projective_solve_visible(L->P_o, L->X_o, &rep, NULL, L->u_r, L->vis_r, L->P_r, L->X, m, n,
                                                ro, L->stage, L->stage_bytes);
    if (st < 0) return st;
    counts[0] += rep.iterations;
    counts[1] += rep.accepted;
    for (i = 0; i < m; ++i) memcpy(L->P + 12 * (size_t)((i + g) % m), L->P_o + 12 * (size_t)i, 12 * sizeof(double));
    memcpy(L->X, L->X_o, 4 * (size_t)n * sizeof(double));
    return SUBSFM_OK;
}

/* Every track triangulated optimally with L->P, from L->X (kept where no start does better). */
static subsfm_status retriangulate(const chain_layout *L, const double *u, const unsigned char *vis, int m, int n)
{
    subsfm_status st = subsfm_proj_triangulate_visible(L->X_o, NULL, u, vis, L->P, L->X, m, n, L->stage,
                                                       L->stage_bytes);
    if (st != SUBSFM_OK) return st;
    memcpy(L->X, L->X_o, 4 * (size_t)n * sizeof(double));
    return SUBSFM_OK;
}

/* Stages 1-2: the factorization's cameras and every track triangulated. */
static subsfm_status chain_start(const chain_layout *L, const double *u, const unsigned char *vis, int m, int n)
{
    subsfm_proj_options po;
    subsfm_proj_info info;
    subsfm_status st;
    subsfm_proj_options_init(&po);
    po.max_iterations = CHAIN_FACTOR_ITERATIONS;
    subsfm_proj_info_init(&info);
    factorization_mask(L->vis_f, vis, m, n);
    st = subsfm_proj_solve_visible(L->P, L->X, NULL, NULL, &info, u, L->vis_f, m, n, &po, L->stage, L->stage_bytes);
    if (st < 0) return st;
    return retriangulate(L, u, vis, m, n);
}

/* Stage 3: Cauchy's loss at CAUCHY_SCALE_PER_MEDIAN times the median error. */
static subsfm_status chain_robust(const chain_layout *L, int counts[2], const double *u, const unsigned char *vis,
                                  int m, int n, size_t n_obs, const subsfm_refine_options *ro)
{
    subsfm_refine_options rc = *ro;
    double med;
    subsfm_status st;
    if (!(observation_errors(L->err, u, vis, L->P, L->X, m, n) < INFINITY)) return SUBSFM_ERR_POINT_AT_INFINITY;
    med = median_of(L->err, n_obs);
    if (!(med > 0.0)) return SUBSFM_OK; /* noise-free: nothing to down-weight */
    rc.loss = SUBSFM_LOSS_CAUCHY;
    rc.loss_scale_px = CAUCHY_SCALE_PER_MEDIAN * med;
    st = refine_in_gauge(L, counts, u, vis, m, n, 0, &rc);
    if (st != SUBSFM_OK) return st;
    return retriangulate(L, u, vis, m, n);
}

/* The gauge image of round r: floor(m frac(r phi)). */
static int gauge_image(int r, int m)
{
    const double f = r * 0.61803398874989485;
    int g = (int)floor((f - floor(f)) * m);
    return g < 0 ? 0 : (g >= m ? m - 1 : g);
}

/* Stage 4: least-squares rounds in rotating gauges until the cost stalls;
 * 1 in *converged when it stalled. */
static subsfm_status chain_rounds(const chain_layout *L, int counts[2], int *converged, const double *u,
                                  const unsigned char *vis, int m, int n, const subsfm_refine_options *ro)
{
    double best = observation_errors(L->err, u, vis, L->P, L->X, m, n);
    int r, stall = 0;
    subsfm_status st;
    *converged = 0;
    for (r = 0; r < CHAIN_MAX_ROUNDS; ++r) {
        double cost;
        st = whiten_frame(L->P, L->X, m, n, L->eig, L->lwork);
        if (st != SUBSFM_OK) return st;
        st = refine_in_gauge(L, counts, u, vis, m, n, gauge_image(r, m), ro);
        /* a gauge image whose camera the refinement refuses in this frame
         * (rank < 3 at its tolerance): the state is unchanged; the round
         * counts as stalled and the next gauge is tried */
        if (st == SUBSFM_ERR_DEGENERATE && r > 0) {
            if (++stall >= CHAIN_STALL_ROUNDS) {
                *converged = 1;
                break;
            }
            continue;
        }
        if (st != SUBSFM_OK) return st;
        st = retriangulate(L, u, vis, m, n);
        if (st != SUBSFM_OK) return st;
        cost = observation_errors(L->err, u, vis, L->P, L->X, m, n);
        if (cost < best * (1.0 - CHAIN_MIN_DECREASE)) {
            best = cost;
            stall = 0;
        } else if (++stall >= CHAIN_STALL_ROUNDS) {
            *converged = 1;
            break;
        }
    }
    return SUBSFM_OK;
}

/* The chain's refinement options: the caller's tolerances and iterations
 * (NULL: CHAIN_REFINE_ITERATIONS), least squares. */
static subsfm_status chain_options(subsfm_refine_options *ro, const subsfm_refine_options *opts)
{
    subsfm_status st = sf_refine_read_options(ro, opts);
    if (st != SUBSFM_OK) return st;
    if (opts == NULL) ro->max_iterations = CHAIN_REFINE_ITERATIONS;
    ro->loss = SUBSFM_LOSS_NONE;
    return SUBSFM_OK;
}

/* Every mask entry 0 or 1, every observed u finite: SUBSFM_OK or the status. */
static subsfm_status chain_check_tracks(const double *u, const unsigned char *visible, int m, int n)
{
    size_t k, mn = (size_t)m * n;
    for (k = 0; k < mn; ++k) {
        if (visible[k] > 1) return SUBSFM_ERR_BAD_OPTION;
        if (visible[k] && !(fabs(u[2 * k]) <= SF_REFINE_MAX_OBSERVATION && fabs(u[2 * k + 1]) <= SF_REFINE_MAX_OBSERVATION))
            return SUBSFM_ERR_NONFINITE;
    }
    return SUBSFM_OK;
}

subsfm_status subsfm_proj_reconstruct_visible(double *P, double *X, subsfm_refine_report *report, const double *u,
                                              const unsigned char *visible, int m, int n,
                                              const subsfm_refine_options *opts, void *work, size_t work_size)
{
    subsfm_refine_options ro;
    subsfm_refine_report rep;
    chain_layout L;
    sf_arena a;
    size_t stage = 0, n_obs, k;
    int counts[2] = { 0, 0 }, converged = 0;
    double initial;
    subsfm_status st;
    if (P == NULL || X == NULL || u == NULL || visible == NULL || work == NULL) return SUBSFM_ERR_NULL_POINTER;
    st = chain_options(&ro, opts);
    if (st != SUBSFM_OK) return st;
    st = sf_refine_check_report(report);
    if (st != SUBSFM_OK) return st;
    st = stage_bytes(&stage, visible, m, n); /* the sizes' and the mask values' checks */
    if (st != SUBSFM_OK) return st;
    n_obs = observed(visible, m, n);
    sf_arena_measure(&a);
    chain_layout_compute(&a, &L, m, n, n_obs, stage);
    st = sf_workspace_check(work, work_size, a.overflow ? (size_t)-1 : sf_arena_total(&a));
    if (st != SUBSFM_OK) return st;
    st = chain_check_tracks(u, visible, m, n);
    if (st != SUBSFM_OK) return st;
    sf_arena_init(&a, work, work_size);
    chain_layout_compute(&a, &L, m, n, n_obs, stage);
    if (a.exhausted || a.overflow) return SUBSFM_ERR_INTERNAL;
    st = chain_start(&L, u, visible, m, n);
    if (st != SUBSFM_OK) return st;
    initial = observation_errors(L.err, u, visible, L.P, L.X, m, n);
    st = chain_robust(&L, counts, u, visible, m, n, n_obs, &ro);
    if (st != SUBSFM_OK) return st;
    st = chain_rounds(&L, counts, &converged, u, visible, m, n, &ro);
    if (st != SUBSFM_OK) return st;
    memcpy(P, L.P, 12 * (size_t)m * sizeof(double));
    for (k = 0; k < 4 * (size_t)n; ++k) X[k] = L.X[k];
    if (report != NULL) {
        subsfm_refine_report_init(&rep);
        rep.initial_cost = initial;
        rep.final_cost = observation_errors(L.err, u, visible, L.P, L.X, m, n);
        rep.iterations = counts[0];
        rep.accepted = counts[1];
        rep.termination = converged ? SUBSFM_REFINE_STOP_COST : SUBSFM_REFINE_STOP_MAX_ITERATIONS;
        *report = rep;
    }
    return converged ? SUBSFM_OK : SUBSFM_NOT_CONVERGED;
}
