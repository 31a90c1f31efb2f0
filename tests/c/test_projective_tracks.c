/* test_projective_tracks.c - Check suite for the entry points over whole
 * sets of incomplete tracks (issue 13): the optimal triangulation with the
 * cameras fixed (subsfm_proj_triangulate_visible) and the library's chain
 * (subsfm_proj_reconstruct_visible), with their workspace queries. Noise-free incomplete tracks recovered to machine
 * precision from no start and from a start far away, the two-view result
 * against a dense search over the pencil of epipolar planes, a planted
 * bad-basin start left for the global optimum, every status, and the memory
 * contract; the chain on generated incomplete scenes: noise-free to machine
 * precision, with noise at the optimum refined from the true cameras, every
 * status. */
#include "testutil.h"
#include "test_refine_scenes.h"
#include "core/linalg.h"
#ifndef SUBSFM_ASAN
#include "alloc_count.h"
#endif

/* About `missing` of the entries unobserved, every track kept in >= 2 images. */
static void draw_mask(unsigned char *vis, uint64_t seed, double missing)
{
    sf_rng g;
    int i, j;
    sf_rng_seed(&g, seed);
    for (i = 0; i < PM; ++i)
        for (j = 0; j < PN; ++j) vis[i * PN + j] = sf_rng_uniform_in(&g, 0.0, 1.0) >= missing;
    for (j = 0; j < PN; ++j) {
        int seen = 0;
        for (i = 0; i < PM; ++i) seen += vis[i * PN + j];
        for (i = 0; i < PM && seen < 2; ++i)
            if (!vis[((i + j) % PM) * PN + j]) { vis[((i + j) % PM) * PN + j] = 1; ++seen; }
    }
}

static int triangulate(double *X, double *cost, const double *u, const unsigned char *vis, const double *P,
                       const double *Xs, int m, int n)
{
    size_t sz = 0;
    tu_buffer ws;
    int st;
    ck_assert_int_eq(subsfm_proj_triangulate_workspace_size(&sz, m, n), SUBSFM_OK);
    ws = tu_alloc(sz, 0);
    st = subsfm_proj_triangulate_visible(X, cost, u, vis, P, Xs, m, n, ws.ptr, sz);
    tu_free(&ws);
    return st;
}

/* The re-projection error sum of X (4 x 1) in the views a, b. */
static double pair_cost(const double *Pa, const double *Pb, const double *ua, const double *ub, const double X[4])
{
    double c = 0.0;
    int v, r, q;
    for (v = 0; v < 2; ++v) {
        const double *P = v ? Pb : Pa, *u = v ? ub : ua;
        double y[3];
        for (r = 0; r < 3; ++r) {
            y[r] = 0.0;
            for (q = 0; q < 4; ++q) y[r] += P[4 * r + q] * X[q];
        }
        c += (y[0] / y[2] - u[0]) * (y[0] / y[2] - u[0]) + (y[1] / y[2] - u[1]) * (y[1] / y[2] - u[1]);
    }
    return c;
}

START_TEST(noise_free_incomplete_tracks_recovered)
{
    pscene s;
    unsigned char vis[PM * PN];
    double u[PM * PN * 2], X[4 * PN], cost[PN], Xfar[4 * PN];
    int k, j, q, trial;
    for (trial = 0; trial < 3; ++trial) {
        draw_projective(&s, 800 + (uint64_t)trial, 0.0);
        draw_mask(vis, 810 + (uint64_t)trial, 0.4);
        memcpy(u, s.u, sizeof u);
        for (k = 0; k < PM * PN; ++k)
            if (!vis[k]) u[2 * k] = u[2 * k + 1] = NAN; /* never read */
        for (k = 0; k < 4 * PN; ++k) Xfar[k] = (k / PN == 3) ? 1.0 : -40.0; /* behind every camera */
        ck_assert_int_eq(triangulate(X, cost, u, vis, s.P, NULL, PM, PN), SUBSFM_OK);
        for (j = 0; j < PN; ++j) {
            double dot = 0.0, nt = 0.0;
            ck_assert_double_lt(cost[j], 1e-18); /* pixels^2 */
            for (q = 0; q < 4; ++q) { dot += X[q * PN + j] * s.X[q * PN + j]; nt += s.X[q * PN + j] * s.X[q * PN + j]; }
            ck_assert_double_gt(fabs(dot) / sqrt(nt), 1.0 - 1e-12); /* unit X parallel to the truth */
        }
        ck_assert_int_eq(triangulate(X, cost, u, vis, s.P, Xfar, PM, PN), SUBSFM_OK);
        for (j = 0; j < PN; ++j) ck_assert_double_lt(cost[j], 1e-18);
    }
}
END_TEST

/* The two-view geometry of the dense search below: the centres C_a, C_b
 * (null vectors of the cameras) and the epipole e_a = P_a C_b. */
typedef struct pencil { const double *Pa, *Pb; double Ca[4], Cb[4], ea[3], eb[3]; } pencil;

static void null_vector(double C[4], const double *P)
{
    double N[16] = { 0.0 }, w[4], work[512];
    int r, q;
    for (r = 0; r < 3; ++r)
        for (q = 0; q < 16; ++q) N[q] += P[4 * r + q / 4] * P[4 * r + q % 4];
    ck_assert_int_eq(sf_sym_eig('V', 4, N, 4, w, work, 512), SUBSFM_OK);
    for (q = 0; q < 4; ++q) C[q] = N[q];
}

static void apply34(double y[3], const double *P, const double *X)
{
    int r;
    for (r = 0; r < 3; ++r) y[r] = P[4 * r] * X[0] + P[4 * r + 1] * X[1] + P[4 * r + 2] * X[2] + P[4 * r + 3] * X[3];
}

static void pencil_init(pencil *g, const double *Pa, const double *Pb)
{
    g->Pa = Pa;
    g->Pb = Pb;
    null_vector(g->Ca, Pa);
    null_vector(g->Cb, Pb);
    apply34(g->ea, Pa, g->Cb);
    apply34(g->eb, Pb, g->Ca);
}

/* The epipolar lines of the plane of direction theta: l_a = e_a x d with
 * d = (cos theta, sin theta, 0), l_b = e_b x P_b X_d for the point X_d =
 * P_a^T (P_a P_a^T)^-1 d of its ray; returns d(u_a, l_a)^2 + d(u_b, l_b)^2. */
static double pencil_cost(double la[3], double lb[3], const pencil *g, double th, const double *ua, const double *ub)
{
    double d[3] = { cos(th), sin(th), 0.0 }, A[9], Xd[4], xd[3], da, db;
    int r, q, piv[3];
    sf_cross3(la, g->ea, d);
    for (r = 0; r < 3; ++r)
        for (q = 0; q < 3; ++q) A[r + 3 * q] = g->Pa[4 * r] * g->Pa[4 * q] + g->Pa[4 * r + 1] * g->Pa[4 * q + 1] +
                                                 g->Pa[4 * r + 2] * g->Pa[4 * q + 2] + g->Pa[4 * r + 3] * g->Pa[4 * q + 3];
    ck_assert_int_eq(sf_lu_solve(3, 1, A, 3, piv, d, 3), SUBSFM_OK);
    for (q = 0; q < 4; ++q) Xd[q] = g->Pa[q] * d[0] + g->Pa[4 + q] * d[1] + g->Pa[8 + q] * d[2];
    apply34(xd, g->Pb, Xd);
    sf_cross3(lb, g->eb, xd);
    da = la[0] * ua[0] + la[1] * ua[1] + la[2];
    db = lb[0] * ub[0] + lb[1] * ub[1] + lb[2];
    return da * da / (la[0] * la[0] + la[1] * la[1]) + db * db / (lb[0] * lb[0] + lb[1] * lb[1]);
}

/* The point whose images are the feet of u_a on l_a and u_b on l_b (the
 * exact intersection of their rays, the DLT of the two). */
static void point_of_lines(double X[4], const pencil *g, const double la[3], const double lb[3], const double *ua,
                           const double *ub)
{
    double x[2][2], N[16] = { 0.0 }, w[4], work[512];
    const double *l[2] = { la, lb }, *u[2] = { ua, ub }, *P[2] = { g->Pa, g->Pb };
    int v, row, a, b;
    for (v = 0; v < 2; ++v) {
        const double t = (l[v][0] * u[v][0] + l[v][1] * u[v][1] + l[v][2]) / (l[v][0] * l[v][0] + l[v][1] * l[v][1]);
        x[v][0] = u[v][0] - t * l[v][0];
        x[v][1] = u[v][1] - t * l[v][1];
        for (row = 0; row < 2; ++row) {
            double r4[4];
            for (a = 0; a < 4; ++a) r4[a] = x[v][row] * P[v][8 + a] - P[v][4 * row + a];
            for (a = 0; a < 4; ++a)
                for (b = 0; b < 4; ++b) N[4 * a + b] += r4[a] * r4[b];
        }
    }
    ck_assert_int_eq(sf_sym_eig('V', 4, N, 4, w, work, 512), SUBSFM_OK);
    for (a = 0; a < 4; ++a) X[a] = N[a];
}

#define PENCIL_SAMPLES 6000

/* The least pencil cost by dense search and a finer one around it; the
 * other local minima of the dense curve in `local` (costs) and `local_th`. */
static double pencil_min(double *th_min, double *local, double *local_th, int *n_local, const pencil *g,
                         const double *ua, const double *ub)
{
    double la[3], lb[3], best = INFINITY, prev2 = INFINITY, prev = INFINITY;
    int k;
    *n_local = 0;
    for (k = 0; k <= PENCIL_SAMPLES + 1; ++k) {
        const double th = PI * k / PENCIL_SAMPLES, c = pencil_cost(la, lb, g, th, ua, ub);
        if (k >= 2 && prev < prev2 && prev < c && *n_local < 8) {
            local[*n_local] = prev;
            local_th[(*n_local)++] = PI * (k - 1) / PENCIL_SAMPLES;
        }
        if (c < best) { best = c; *th_min = th; }
        prev2 = prev;
        prev = c;
    }
    for (k = -1000; k <= 1000; ++k) {
        const double th = *th_min + PI / PENCIL_SAMPLES * k / 1000.0, c = pencil_cost(la, lb, g, th, ua, ub);
        if (c < best) { best = c; *th_min = th; }
    }
    return best;
}

START_TEST(two_views_reach_the_pencil_minimum)
{
    pscene s;
    unsigned char vis[2 * PN];
    double X[4 * PN], cost[PN], u[2 * PN * 2], P[24], Xs[4 * PN];
    int j, q, trial, planted = 0;
    for (j = 0; j < 2 * PN; ++j) vis[j] = 1;
    for (trial = 0; trial < 8; ++trial) {
        pencil g;
        sf_rng rg;
        draw_projective(&s, 830 + (uint64_t)trial, 2.0);
        memcpy(P, s.P, sizeof P);
        memcpy(u, s.u, sizeof u);
        /* trials 2..: mismatches, each observation anywhere in the 640 x 480 image:
         * then some tracks have several local minima */
        sf_rng_seed(&rg, 840 + (uint64_t)trial);
        for (j = 0; trial >= 2 && j < 2 * PN; ++j) {
            u[2 * j] = sf_rng_uniform_in(&rg, 0.0, 640.0);
            u[2 * j + 1] = sf_rng_uniform_in(&rg, 0.0, 480.0);
        }
        pencil_init(&g, P, P + 12);
        ck_assert_int_eq(triangulate(X, cost, u, vis, P, NULL, 2, PN), SUBSFM_OK);
        memcpy(Xs, X, sizeof Xs);
        for (j = 0; j < PN; ++j) {
            double th, local[8], local_th[8], la[3], lb[3], Xj[4];
            const double *ua = u + 2 * j, *ub = u + 2 * (PN + j);
            int nl, k;
            const double ref = pencil_min(&th, local, local_th, &nl, &g, ua, ub);
            for (q = 0; q < 4; ++q) Xj[q] = X[q * PN + j];
            ck_assert_double_lt(fabs(cost[j] - pair_cost(P, P + 12, ua, ub, Xj)), 1e-9 * (1.0 + cost[j]));
            /* the global minimum (the search's own resolution may leave it a little above) */
            ck_assert_double_le(cost[j], ref * (1.0 + 1e-6) + 1e-9);
            /* plant the start in the worst other basin */
            for (k = 0; k < nl; ++k)
                if (local[k] > ref + 1.0) {
                    double Xb[4];
                    pencil_cost(la, lb, &g, local_th[k], ua, ub);
                    point_of_lines(Xb, &g, la, lb, ua, ub);
                    ck_assert_double_lt(fabs(pair_cost(P, P + 12, ua, ub, Xb) - local[k]), 1e-6 * (1.0 + local[k]));
                    for (q = 0; q < 4; ++q) Xs[q * PN + j] = Xb[q];
                    ++planted;
                    break;
                }
        }
        /* from the planted starts: the global minimum again, never their basins */
        ck_assert_int_eq(triangulate(X, cost, u, vis, P, Xs, 2, PN), SUBSFM_OK);
        for (j = 0; j < PN; ++j) {
            double th, local[8], local_th[8];
            int nl;
            const double ref = pencil_min(&th, local, local_th, &nl, &g, u + 2 * j, u + 2 * (PN + j));
            ck_assert_double_le(cost[j], ref * (1.0 + 1e-6) + 1e-9);
        }
    }
    ck_assert_int_gt(planted, 0);
}
END_TEST

START_TEST(every_status)
{
    pscene s;
    unsigned char vis[PM * PN];
    double X[4 * PN], Xo[4 * PN], P[PM * 12], u[PM * PN * 2];
    size_t sz;
    tu_buffer ws, mis;
    draw_projective(&s, 850, 1.0);
    draw_mask(vis, 851, 0.3);
    memcpy(P, s.P, sizeof P);
    memcpy(u, s.u, sizeof u);
    ck_assert_int_eq(subsfm_proj_triangulate_workspace_size(NULL, PM, PN), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_proj_triangulate_workspace_size(&sz, 1, PN), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_proj_triangulate_workspace_size(&sz, PM, 0), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_proj_triangulate_workspace_size(&sz, 100001, 10), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_proj_triangulate_workspace_size(&sz, PM, PN), SUBSFM_OK);
    ws = tu_alloc(sz, 0);
    mis = tu_alloc(sz + 8, 8);
    for (sz = 0; sz < 4 * PN; ++sz) Xo[sz] = X[sz] = 7.0;
    subsfm_proj_triangulate_workspace_size(&sz, PM, PN);
    ck_assert_int_eq(subsfm_proj_triangulate_visible(NULL, NULL, u, vis, P, NULL, PM, PN, ws.ptr, sz), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_proj_triangulate_visible(X, NULL, NULL, vis, P, NULL, PM, PN, ws.ptr, sz), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_proj_triangulate_visible(X, NULL, u, vis, NULL, NULL, PM, PN, ws.ptr, sz), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_proj_triangulate_visible(X, NULL, u, vis, P, NULL, PM, PN, NULL, sz), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_proj_triangulate_visible(X, NULL, u, vis, P, NULL, 1, PN, ws.ptr, sz), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_proj_triangulate_visible(X, NULL, u, vis, P, NULL, PM, PN, ws.ptr, sz - 1), SUBSFM_ERR_WORKSPACE_TOO_SMALL);
    ck_assert_int_eq(subsfm_proj_triangulate_visible(X, NULL, u, vis, P, NULL, PM, PN, mis.ptr, sz), SUBSFM_ERR_WORKSPACE_MISALIGNED);
    vis[3] = 2;
    ck_assert_int_eq(subsfm_proj_triangulate_visible(X, NULL, u, vis, P, NULL, PM, PN, ws.ptr, sz), SUBSFM_ERR_BAD_OPTION);
    vis[3] = 1;
    P[5] = NAN;
    ck_assert_int_eq(subsfm_proj_triangulate_visible(X, NULL, u, vis, P, NULL, PM, PN, ws.ptr, sz), SUBSFM_ERR_NONFINITE);
    P[5] = s.P[5];
    u[2 * 3 + 1] = INFINITY; /* observed (vis[3] = 1) */
    ck_assert_int_eq(subsfm_proj_triangulate_visible(X, NULL, u, vis, P, NULL, PM, PN, ws.ptr, sz), SUBSFM_ERR_NONFINITE);
    u[2 * 3 + 1] = s.u[2 * 3 + 1];
    X[0] = NAN;
    ck_assert_int_eq(subsfm_proj_triangulate_visible(Xo, NULL, u, vis, P, X, PM, PN, ws.ptr, sz), SUBSFM_ERR_NONFINITE);
    X[0] = 7.0;
    ck_assert(memcmp(X, Xo, sizeof X) == 0); /* untouched on every error */
    /* a camera of zeros: every projection of its tracks at infinity */
    memset(P + 12, 0, 12 * sizeof(double));
    ck_assert_int_eq(subsfm_proj_triangulate_visible(Xo, NULL, u, NULL, P, NULL, PM, PN, ws.ptr, sz), SUBSFM_ERR_POINT_AT_INFINITY);
    ck_assert(memcmp(X, Xo, sizeof X) == 0);
    tu_free(&ws);
    tu_free(&mis);
}
END_TEST

START_TEST(track_seen_once_left_out_and_memory_contract)
{
    pscene s;
    unsigned char vis[PM * PN], vis0[PM * PN];
    double X[4 * PN], cost[PN], u0[PM * PN * 2];
    size_t sz;
    tu_buffer ws;
    int i, allocations = 0, st;
    draw_projective(&s, 860, 0.5);
    draw_mask(vis, 861, 0.3);
    for (i = 0; i < PM; ++i) vis[i * PN + 4] = i == 2; /* track 4 seen once */
    memcpy(vis0, vis, sizeof vis);
    memcpy(u0, s.u, sizeof u0);
    (void)tu_max_abs_diff; /* testutil.h's, unused here */
    ck_assert_int_eq(subsfm_proj_triangulate_workspace_size(&sz, PM, PN), SUBSFM_OK);
    ws = tu_alloc(sz, 0);
    ck_assert_int_eq(subsfm_proj_triangulate_visible(X, cost, s.u, vis, s.P, NULL, PM, PN, ws.ptr, sz), SUBSFM_OK);
#ifndef SUBSFM_ASAN
    ac_reset();
    st = subsfm_proj_triangulate_visible(X, cost, s.u, vis, s.P, NULL, PM, PN, ws.ptr, sz);
    allocations = (int)ac_count();
#else
    st = subsfm_proj_triangulate_visible(X, cost, s.u, vis, s.P, NULL, PM, PN, ws.ptr, sz);
#endif
    ck_assert_int_eq(st, SUBSFM_OK);
    ck_assert_int_eq(allocations, 0);
    ck_assert(memcmp(vis, vis0, sizeof vis) == 0 && memcmp(u0, s.u, sizeof u0) == 0);
    for (i = 0; i < 4; ++i) ck_assert(X[i * PN + 4] == 0.0);
    ck_assert(cost[4] == 0.0);
    ck_assert_double_gt(cost[5], 0.0);
    tu_free(&ws);
}
END_TEST

/* A section 5.1 scene of CN tracks in CM images, about 35% of the entries
 * unobserved, every track kept in >= 2 images. */
#define CM 8
#define CN 60
typedef struct cscene { double u[CM * CN * 2], P[CM * 12], X[4 * CN]; unsigned char vis[CM * CN]; } cscene;

static void draw_chain_scene(cscene *c, uint64_t seed, double noise_px)
{
    subsfm_proj_scene_options o;
    sf_rng g;
    int i, j;
    subsfm_proj_scene_options_init(&o);
    o.n = CN;
    o.m = CM;
    o.noise_px = noise_px;
    o.seed = seed;
    ck_assert_int_eq(subsfm_proj_scene_generate(c->u, c->P, c->X, &o), SUBSFM_OK);
    sf_rng_seed(&g, seed + 1);
    for (i = 0; i < CM * CN; ++i) c->vis[i] = sf_rng_uniform_in(&g, 0.0, 1.0) >= 0.35;
    for (j = 0; j < CN; ++j) {
        int seen = 0;
        for (i = 0; i < CM; ++i) seen += c->vis[i * CN + j];
        for (i = 0; i < CM && seen < 2; ++i)
            if (!c->vis[((i + j) % CM) * CN + j]) { c->vis[((i + j) % CM) * CN + j] = 1; ++seen; }
    }
    for (i = 0; i < CM * CN; ++i)
        if (!c->vis[i]) c->u[2 * i] = c->u[2 * i + 1] = NAN; /* never read */
}

static int reconstruct(double *P, double *X, subsfm_refine_report *rep, const cscene *c)
{
    size_t sz = 0;
    tu_buffer ws;
    int st;
    ck_assert_int_eq(subsfm_proj_reconstruct_visible_workspace_size(&sz, c->vis, CM, CN), SUBSFM_OK);
    ws = tu_alloc(sz, 0);
    subsfm_refine_report_init(rep);
    st = subsfm_proj_reconstruct_visible(P, X, rep, c->u, c->vis, CM, CN, NULL, ws.ptr, sz);
    tu_free(&ws);
    return st;
}

static double observed_count(const cscene *c)
{
    int k, n = 0;
    for (k = 0; k < CM * CN; ++k) n += c->vis[k];
    return n;
}

START_TEST(chain_noise_free_to_machine_precision)
{
    static cscene c;
    double P[CM * 12], X[4 * CN];
    subsfm_refine_report rep;
    int trial;
    for (trial = 0; trial < 3; ++trial) {
        draw_chain_scene(&c, 900 + 10 * (uint64_t)trial, 0.0);
        ck_assert_int_eq(reconstruct(P, X, &rep, &c), SUBSFM_OK);
        ck_assert_double_lt(sqrt(rep.final_cost / observed_count(&c)), 1e-9); /* pixels */
        ck_assert_double_le(rep.final_cost, rep.initial_cost);
    }
}
END_TEST

START_TEST(chain_reaches_the_optimum_of_the_true_cameras)
{
    static cscene c;
    double P[CM * 12], X[4 * CN], Xt[4 * CN], Pr[CM * 12], Xr[4 * CN];
    subsfm_refine_report rep, rr;
    subsfm_refine_options ro;
    size_t sz;
    tu_buffer ws;
    int trial;
    subsfm_refine_options_init(&ro);
    ro.max_iterations = 500;
    for (trial = 0; trial < 3; ++trial) {
        draw_chain_scene(&c, 950 + 10 * (uint64_t)trial, 1.0);
        ck_assert_int_eq(reconstruct(P, X, &rep, &c), SUBSFM_OK);
        /* the reference: the true cameras, every track triangulated optimally, refined */
        ck_assert_int_eq(triangulate(Xt, NULL, c.u, c.vis, c.P, NULL, CM, CN), SUBSFM_OK);
        ck_assert_int_eq(subsfm_refine_projective_visible_workspace_size(&sz, c.vis, CM, CN, &ro), SUBSFM_OK);
        ws = tu_alloc(sz, 0);
        subsfm_refine_report_init(&rr);
        ck_assert_int_ge(subsfm_refine_projective_solve_visible(Pr, Xr, &rr, NULL, c.u, c.vis, c.P, Xt, CM, CN, &ro,
                                                                ws.ptr, sz), 0);
        tu_free(&ws);
        ck_assert_double_le(rep.final_cost, rr.final_cost * (1.0 + 1e-6));
        ck_assert_double_lt(sqrt(rep.final_cost / (2.0 * observed_count(&c))), 1.0); /* per coordinate: below the noise */
    }
}
END_TEST

START_TEST(chain_every_status)
{
    static cscene c;
    double P[CM * 12], X[4 * CN], P0[CM * 12];
    subsfm_refine_report rep;
    subsfm_refine_options ro;
    size_t sz;
    tu_buffer ws, mis;
    int k;
    draw_chain_scene(&c, 990, 1.0);
    for (k = 0; k < CM * 12; ++k) P[k] = P0[k] = 3.0;
    ck_assert_int_eq(subsfm_proj_reconstruct_visible_workspace_size(NULL, c.vis, CM, CN), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_proj_reconstruct_visible_workspace_size(&sz, c.vis, 1, CN), SUBSFM_ERR_BAD_SIZE);
    ck_assert_int_eq(subsfm_proj_reconstruct_visible_workspace_size(&sz, c.vis, CM, CN), SUBSFM_OK);
    ws = tu_alloc(sz, 0);
    mis = tu_alloc(sz + 8, 8);
    subsfm_refine_report_init(&rep);
    ck_assert_int_eq(subsfm_proj_reconstruct_visible(P, X, &rep, c.u, NULL, CM, CN, NULL, ws.ptr, sz), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_proj_reconstruct_visible(NULL, X, &rep, c.u, c.vis, CM, CN, NULL, ws.ptr, sz), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_proj_reconstruct_visible(P, X, &rep, c.u, c.vis, CM, CN, NULL, ws.ptr, sz - 1), SUBSFM_ERR_WORKSPACE_TOO_SMALL);
    ck_assert_int_eq(subsfm_proj_reconstruct_visible(P, X, &rep, c.u, c.vis, CM, CN, NULL, mis.ptr, sz), SUBSFM_ERR_WORKSPACE_MISALIGNED);
    subsfm_refine_options_init(&ro);
    ro.struct_size = 3;
    ck_assert_int_eq(subsfm_proj_reconstruct_visible(P, X, &rep, c.u, c.vis, CM, CN, &ro, ws.ptr, sz), SUBSFM_ERR_BAD_STRUCT_SIZE);
    subsfm_refine_options_init(&ro);
    ro.max_iterations = -1;
    ck_assert_int_eq(subsfm_proj_reconstruct_visible(P, X, &rep, c.u, c.vis, CM, CN, &ro, ws.ptr, sz), SUBSFM_ERR_BAD_OPTION);
    rep.struct_size = 1;
    ck_assert_int_eq(subsfm_proj_reconstruct_visible(P, X, &rep, c.u, c.vis, CM, CN, NULL, ws.ptr, sz), SUBSFM_ERR_BAD_STRUCT_SIZE);
    subsfm_refine_report_init(&rep);
    c.vis[5] = 9;
    ck_assert_int_eq(subsfm_proj_reconstruct_visible_workspace_size(&sz, c.vis, CM, CN), SUBSFM_ERR_BAD_OPTION);
    ck_assert_int_eq(subsfm_proj_reconstruct_visible(P, X, &rep, c.u, c.vis, CM, CN, NULL, ws.ptr, sz), SUBSFM_ERR_BAD_OPTION);
    c.vis[5] = 1;
    c.u[11] = NAN;
    ck_assert_int_eq(subsfm_proj_reconstruct_visible(P, X, &rep, c.u, c.vis, CM, CN, NULL, ws.ptr, sz), SUBSFM_ERR_NONFINITE);
    c.u[11] = 100.0;
    /* image 3 sees 5 tracks: no stage can place its camera */
    for (k = 5; k < CN; ++k) c.vis[3 * CN + k] = 0;
    for (k = 0; k < CN; ++k) {
        int i, seen = 0;
        for (i = 0; i < CM; ++i) seen += c.vis[i * CN + k];
        if (seen < 2) c.vis[(3 + 1) * CN + k] = c.vis[(3 + 2) * CN + k] = 1;
    }
    for (k = 0; k < CM * CN; ++k)
        if (c.vis[k] && !isfinite(c.u[2 * k])) c.u[2 * k] = c.u[2 * k + 1] = 100.0;
    ck_assert_int_eq(subsfm_proj_reconstruct_visible_workspace_size(&sz, c.vis, CM, CN), SUBSFM_OK);
    ck_assert_int_eq(subsfm_proj_reconstruct_visible(P, X, &rep, c.u, c.vis, CM, CN, NULL, ws.ptr, sz), SUBSFM_ERR_DEGENERATE);
    ck_assert(memcmp(P, P0, sizeof P) == 0); /* untouched on every error */
    tu_free(&ws);
    tu_free(&mis);
}
END_TEST

static Suite *projective_tracks_suite(void)
{
    Suite *s = suite_create("projective_tracks");
    TCase *tc = tcase_create("triangulate");
    tcase_set_timeout(tc, 120);
    tcase_add_test(tc, noise_free_incomplete_tracks_recovered);
    tcase_add_test(tc, two_views_reach_the_pencil_minimum);
    tcase_add_test(tc, every_status);
    tcase_add_test(tc, track_seen_once_left_out_and_memory_contract);
    suite_add_tcase(s, tc);
    tc = tcase_create("chain");
    tcase_set_timeout(tc, 300);
    tcase_add_test(tc, chain_noise_free_to_machine_precision);
    tcase_add_test(tc, chain_reaches_the_optimum_of_the_true_cameras);
    tcase_add_test(tc, chain_every_status);
    suite_add_tcase(s, tc);
    return s;
}

int main(void) { return tu_run_suite(projective_tracks_suite()); }
