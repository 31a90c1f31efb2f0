/* test_refine_projective_visible.c - Check suite for the projective
 * refinement with a visibility mask (issue 13):
 * subsfm_refine_projective_solve_visible() and its workspace query. Masked
 * noise-free scenes reach machine precision, unobserved entries are never
 * read, the all-ones mask gives the dense bits, every status of the mask
 * rules, and the memory contract. */
#include "testutil.h"
#include "test_refine_scenes.h"
#ifndef SUBSFM_ASAN
#include "alloc_count.h"
#endif

/* A mask with a fraction `missing` of the entries of images 1.. unobserved
 * at random, repaired to the rules: each point seen in >= 2 images (image 0
 * is kept whole), each image i >= 1 sees >= 6 points. */
static void draw_mask(unsigned char *vis, uint64_t seed, double missing)
{
    sf_rng g;
    int i, j;
    sf_rng_seed(&g, seed);
    for (j = 0; j < PN; ++j) vis[j] = 1;
    for (i = 1; i < PM; ++i)
        for (j = 0; j < PN; ++j) vis[i * PN + j] = sf_rng_uniform_in(&g, 0.0, 1.0) >= missing;
    for (j = 0; j < PN; ++j) {
        int seen = 0;
        for (i = 0; i < PM; ++i) seen += vis[i * PN + j];
        if (seen < 2) vis[(1 + j % (PM - 1)) * PN + j] = 1;
    }
    for (i = 1; i < PM; ++i) {
        int seen = 0;
        for (j = 0; j < PN; ++j) seen += vis[i * PN + j];
        for (j = 0; j < PN && seen < 6; ++j)
            if (!vis[i * PN + j]) { vis[i * PN + j] = 1; ++seen; }
    }
}

static int count(const unsigned char *vis)
{
    int k, n = 0;
    for (k = 0; k < PM * PN; ++k) n += vis[k];
    return n;
}

/* A masked solve with a workspace of exactly the masked query's size. */
static int solve_masked(proj_out *o, const double *u, const unsigned char *vis, const double *P,
                        const double *X, const subsfm_refine_options *opts)
{
    size_t sz = 0;
    tu_buffer ws;
    int st;
    ck_assert_int_eq(subsfm_refine_projective_visible_workspace_size(&sz, vis, PM, PN, opts), SUBSFM_OK);
    ws = tu_alloc(sz, 0);
    subsfm_refine_report_init(&o->rep);
    st = subsfm_refine_projective_solve_visible(o->P, o->X, &o->rep, o->hist, u, vis, P, X, PM, PN,
                                                opts, ws.ptr, sz);
    tu_free(&ws);
    return st;
}

START_TEST(masked_noise_free_reaches_machine_precision)
{
    pscene s;
    double P[PM * 12], X[4 * PN], u[PM * PN * 2];
    unsigned char vis[PM * PN];
    proj_out o;
    int k, trial;
    for (trial = 0; trial < 3; ++trial) {
        draw_projective(&s, 500 + (uint64_t)trial, 0.0);
        perturb_projective(P, X, &s, 510 + (uint64_t)trial, 2e-4);
        draw_mask(vis, 520 + (uint64_t)trial, 0.3);
        ck_assert_int_lt(count(vis), PM * PN * 85 / 100); /* about 25% missing after the repair */
        memcpy(u, s.u, sizeof u);
        for (k = 0; k < PM * PN; ++k)
            if (!vis[k]) u[2 * k] = u[2 * k + 1] = NAN; /* never read */
        ck_assert_int_eq(solve_masked(&o, u, vis, P, X, NULL), SUBSFM_OK);
        ck_assert_double_gt(o.rep.initial_cost, 1.0);
        ck_assert_double_lt(sqrt(o.rep.final_cost / (2.0 * count(vis))), 1e-10); /* pixels */
        ck_assert(memcmp(o.P, P, 12 * sizeof(double)) == 0); /* P_0 held */
        for (k = 0; k < o.rep.iterations; ++k) ck_assert(o.hist[k + 1] <= o.hist[k]);
    }
}
END_TEST

/* NaN, 1e300 or the true values in the unobserved entries: the same bits. */
START_TEST(masked_never_reads_unobserved_entries)
{
    pscene s;
    double P[PM * 12], X[4 * PN], u[PM * PN * 2];
    const double fills[] = { NAN, 1e300, -INFINITY };
    unsigned char vis[PM * PN];
    proj_out ref, o;
    int k, f;
    draw_projective(&s, 530, 1.0);
    perturb_projective(P, X, &s, 531, 2e-4);
    draw_mask(vis, 532, 0.3);
    ck_assert_int_eq(solve_masked(&ref, s.u, vis, P, X, NULL), SUBSFM_OK);
    for (f = 0; f < 3; ++f) {
        memcpy(u, s.u, sizeof u);
        for (k = 0; k < PM * PN; ++k)
            if (!vis[k]) u[2 * k] = u[2 * k + 1] = fills[f];
        ck_assert_int_eq(solve_masked(&o, u, vis, P, X, NULL), SUBSFM_OK);
        ck_assert(memcmp(o.P, ref.P, sizeof o.P) == 0 && memcmp(o.X, ref.X, sizeof o.X) == 0);
        ck_assert(o.rep.final_cost == ref.rep.final_cost);
    }
}
END_TEST

/* An all-ones mask is the dense solve, bit for bit, and so is NULL; the
 * dense workspace size serves any mask. */
START_TEST(masked_all_ones_is_dense)
{
    pscene s;
    double P[PM * 12], X[4 * PN];
    unsigned char vis[PM * PN];
    proj_out dense, o;
    size_t dsz, msz;
    draw_projective(&s, 540, 1.0);
    perturb_projective(P, X, &s, 541, 1e-3);
    memset(vis, 1, sizeof vis);
    ck_assert_int_eq(solve_projective(&dense, s.u, P, X, NULL), SUBSFM_OK);
    ck_assert_int_eq(solve_masked(&o, s.u, vis, P, X, NULL), SUBSFM_OK);
    ck_assert(memcmp(o.P, dense.P, sizeof o.P) == 0 && memcmp(o.X, dense.X, sizeof o.X) == 0);
    ck_assert(o.rep.final_cost == dense.rep.final_cost && o.rep.iterations == dense.rep.iterations);
    ck_assert_int_eq(solve_masked(&o, s.u, NULL, P, X, NULL), SUBSFM_OK);
    ck_assert(memcmp(o.P, dense.P, sizeof o.P) == 0);
    ck_assert_int_eq(subsfm_refine_projective_workspace_size(&dsz, PM, PN, NULL), SUBSFM_OK);
    ck_assert_int_eq(subsfm_refine_projective_visible_workspace_size(&msz, vis, PM, PN, NULL), SUBSFM_OK);
    ck_assert(dsz == msz);
    draw_mask(vis, 542, 0.4);
    ck_assert_int_eq(subsfm_refine_projective_visible_workspace_size(&msz, vis, PM, PN, NULL), SUBSFM_OK);
    ck_assert(msz < dsz);
}
END_TEST

/* A point that image i does not observe may project to infinity there. */
START_TEST(masked_unobserved_point_at_infinity)
{
    pscene s;
    double P[PM * 12], X[4 * PN];
    unsigned char vis[PM * PN];
    proj_out o;
    int a, j = 7;
    draw_projective(&s, 550, 0.5);
    memcpy(P, s.P, sizeof P);
    memcpy(X, s.X, sizeof X);
    /* move X_7 onto the focal plane of camera 3: P_3 row 2 . X_7 = 0 */
    {
        double d = 0.0, nn = 0.0;
        for (a = 0; a < 4; ++a) d += P[12 * 3 + 8 + a] * X[a * PN + j];
        for (a = 0; a < 3; ++a) nn += P[12 * 3 + 8 + a] * P[12 * 3 + 8 + a];
        for (a = 0; a < 3; ++a) X[a * PN + j] -= d * P[12 * 3 + 8 + a] / nn;
    }
    memset(vis, 1, sizeof vis);
    ck_assert_int_eq(solve_masked(&o, s.u, vis, P, X, NULL), SUBSFM_ERR_POINT_AT_INFINITY);
    vis[3 * PN + j] = 0;
    ck_assert_int_eq(solve_masked(&o, s.u, vis, P, X, NULL), SUBSFM_OK);
}
END_TEST

/* The status of a masked solve with a workspace of the dense size. */
static int masked_status(const double *u, const unsigned char *vis, const double *P, const double *X)
{
    proj_out o;
    size_t sz;
    tu_buffer ws;
    int st;
    ck_assert_int_eq(subsfm_refine_projective_workspace_size(&sz, PM, PN, NULL), SUBSFM_OK);
    ws = tu_alloc(sz, 0);
    st = subsfm_refine_projective_solve_visible(o.P, o.X, NULL, NULL, u, vis, P, X, PM, PN, NULL,
                                                ws.ptr, sz);
    tu_free(&ws);
    return st;
}

START_TEST(masked_every_status)
{
    pscene s;
    double u[PM * PN * 2];
    unsigned char vis[PM * PN], bad[PM * PN];
    size_t sz;
    tu_buffer ws;
    proj_out o;
    int i, j;
    draw_projective(&s, 560, 1.0);
    draw_mask(vis, 561, 0.3);
    ck_assert_int_eq(masked_status(s.u, vis, s.P, s.X), SUBSFM_OK);
    memcpy(bad, vis, sizeof bad);
    bad[2 * PN + 4] = 2;
    ck_assert_int_eq(masked_status(s.u, bad, s.P, s.X), SUBSFM_ERR_BAD_OPTION);
    ck_assert_int_eq(subsfm_refine_projective_visible_workspace_size(&sz, bad, PM, PN, NULL),
                     SUBSFM_ERR_BAD_OPTION);
    /* a point seen in one image only */
    memcpy(bad, vis, sizeof bad);
    for (i = 1; i < PM; ++i) bad[i * PN + 9] = 0;
    ck_assert_int_eq(masked_status(s.u, bad, s.P, s.X), SUBSFM_ERR_DEGENERATE);
    /* an image that sees 5 points */
    memcpy(bad, vis, sizeof bad);
    for (j = 5; j < PN; ++j) bad[4 * PN + j] = 0;
    for (j = 0; j < PN; ++j) bad[j] = 1, bad[PN + j] = 1; /* every point still seen twice */
    ck_assert_int_eq(masked_status(s.u, bad, s.P, s.X), SUBSFM_ERR_DEGENERATE);
    /* every point seen in exactly 2 images: 80 residuals for 51 + 60 unknowns */
    memset(bad, 0, sizeof bad);
    for (j = 0; j < PN; ++j) {
        bad[(j % PM) * PN + j] = 1;
        bad[((j + 1) % PM) * PN + j] = 1;
    }
    for (i = 1; i < PM; ++i) {
        int seen = 0;
        for (j = 0; j < PN; ++j) seen += bad[i * PN + j];
        ck_assert_int_ge(seen, 6);
    }
    ck_assert_int_eq(masked_status(s.u, bad, s.P, s.X), SUBSFM_ERR_BAD_SIZE);
    /* an observed NaN; the same value unobserved is fine */
    memcpy(u, s.u, sizeof u);
    for (j = 0; j < PN && vis[3 * PN + j]; ++j) {}
    ck_assert_int_lt(j, PN);
    u[2 * (3 * PN + j)] = NAN;
    ck_assert_int_eq(masked_status(u, vis, s.P, s.X), SUBSFM_OK);
    for (j = 0; j < PN && !vis[3 * PN + j]; ++j) {}
    u[2 * (3 * PN + j)] = NAN;
    ck_assert_int_eq(masked_status(u, vis, s.P, s.X), SUBSFM_ERR_NONFINITE);
    /* workspace: the masked size, one byte short */
    ck_assert_int_eq(subsfm_refine_projective_visible_workspace_size(&sz, vis, PM, PN, NULL), SUBSFM_OK);
    ws = tu_alloc(sz, 0);
    ck_assert_int_eq(subsfm_refine_projective_solve_visible(o.P, o.X, NULL, NULL, s.u, vis, s.P, s.X, PM,
                                                            PN, NULL, ws.ptr, sz - 1),
                     SUBSFM_ERR_WORKSPACE_TOO_SMALL);
    ck_assert_int_eq(subsfm_refine_projective_solve_visible(o.P, o.X, NULL, NULL, s.u, vis, s.P, s.X, PM,
                                                            PN, NULL, ws.ptr, sz),
                     SUBSFM_OK);
    ck_assert_int_eq(subsfm_refine_projective_solve_visible(NULL, o.X, NULL, NULL, s.u, vis, s.P, s.X, PM,
                                                            PN, NULL, ws.ptr, sz),
                     SUBSFM_ERR_NULL_POINTER);
    tu_free(&ws);
    ck_assert_int_eq(subsfm_refine_projective_visible_workspace_size(NULL, vis, PM, PN, NULL),
                     SUBSFM_ERR_NULL_POINTER);
}
END_TEST

/* No allocation; the mask, u, P and X unmodified; outputs untouched on error. */
START_TEST(masked_memory_contract)
{
    pscene s;
    unsigned char vis[PM * PN], vis0[PM * PN];
    double u0[PM * PN * 2], P0[PM * 12], X0[4 * PN], Po[PM * 12];
    size_t sz;
    tu_buffer ws;
    int st, allocations = 0;
    draw_projective(&s, 570, 1.0);
    draw_mask(vis, 571, 0.3);
    memcpy(vis0, vis, sizeof vis);
    memcpy(u0, s.u, sizeof u0);
    memcpy(P0, s.P, sizeof P0);
    memcpy(X0, s.X, sizeof X0);
    ck_assert_int_eq(subsfm_refine_projective_visible_workspace_size(&sz, vis, PM, PN, NULL), SUBSFM_OK);
    ws = tu_alloc(sz, 0);
    (void)tu_max_abs_diff; /* testutil.h's, unused here */
    /* a warm-up solve first (OpenBLAS may set up buffers on its first use) */
    ck_assert_int_eq(subsfm_refine_projective_solve_visible(Po, s.X, NULL, NULL, s.u, vis, s.P, X0, PM,
                                                            PN, NULL, ws.ptr, sz), SUBSFM_OK);
#ifndef SUBSFM_ASAN
    ac_reset();
    st = subsfm_refine_projective_solve_visible(Po, s.X, NULL, NULL, s.u, vis, s.P, X0, PM, PN, NULL,
                                                ws.ptr, sz);
    allocations = (int)ac_count();
#else
    st = subsfm_refine_projective_solve_visible(Po, s.X, NULL, NULL, s.u, vis, s.P, X0, PM, PN, NULL,
                                                ws.ptr, sz);
#endif
    ck_assert_int_eq(st, SUBSFM_OK);
    ck_assert_int_eq(allocations, 0);
    ck_assert(memcmp(vis, vis0, sizeof vis) == 0 && memcmp(u0, s.u, sizeof u0) == 0 &&
              memcmp(P0, s.P, sizeof P0) == 0);
    memcpy(Po, P0, sizeof Po);
    vis[PN + 2] = 7;
    ck_assert_int_eq(subsfm_refine_projective_solve_visible(Po, s.X, NULL, NULL, s.u, vis, s.P, X0, PM,
                                                            PN, NULL, ws.ptr, sz),
                     SUBSFM_ERR_BAD_OPTION);
    ck_assert(memcmp(Po, P0, sizeof Po) == 0);
    tu_free(&ws);
}
END_TEST

static Suite *refine_projective_visible_suite(void)
{
    Suite *s = suite_create("refine_projective_visible");
    TCase *tc = tcase_create("masked");
    tcase_set_timeout(tc, 120);
    tcase_add_test(tc, masked_noise_free_reaches_machine_precision);
    tcase_add_test(tc, masked_never_reads_unobserved_entries);
    tcase_add_test(tc, masked_all_ones_is_dense);
    tcase_add_test(tc, masked_unobserved_point_at_infinity);
    tcase_add_test(tc, masked_every_status);
    tcase_add_test(tc, masked_memory_contract);
    suite_add_tcase(s, tc);
    return s;
}

int main(void) { return tu_run_suite(refine_projective_visible_suite()); }
