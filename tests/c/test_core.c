/* test_core.c - Check suite for src/core: status texts, version, arena,
 * workspace checks, RNG determinism, rotations and the LAPACK layer. */
#include "testutil.h"
#include "core/core.h"
#include "core/linalg.h"
#include "core/dlr.h"
#ifndef SUBSFM_ASAN
#include "alloc_count.h"
#endif
#include <stdint.h>

START_TEST(version_macro_matches_runtime)
{
    char expect[32];
    ck_assert_int_eq(subsfm_version_number(), SUBSFM_VERSION_NUMBER);
    ck_assert_int_eq(SUBSFM_VERSION_NUMBER,
                     SUBSFM_VERSION_MAJOR * 10000 + SUBSFM_VERSION_MINOR * 100 + SUBSFM_VERSION_PATCH);
    snprintf(expect, sizeof expect, "%d.%d.%d", SUBSFM_VERSION_MAJOR, SUBSFM_VERSION_MINOR, SUBSFM_VERSION_PATCH);
    ck_assert_str_eq(subsfm_version_string(), expect);
}
END_TEST

START_TEST(every_status_has_a_distinct_text)
{
    const char *unknown = subsfm_status_string(12345);
    int a, b;
    ck_assert_ptr_nonnull(unknown);
    ck_assert_str_eq(unknown, "unknown subsfm status");
    ck_assert_str_eq(subsfm_status_string(-1000), unknown);
    for (a = SUBSFM_ERR_INTERNAL; a <= SUBSFM_NOT_CONVERGED; ++a) {
        const char *ta = subsfm_status_string(a);
        ck_assert_ptr_nonnull(ta);
        ck_assert_str_ne(ta, unknown);
        for (b = a + 1; b <= SUBSFM_NOT_CONVERGED; ++b) ck_assert_str_ne(ta, subsfm_status_string(b));
    }
    ck_assert_str_eq(subsfm_status_string(SUBSFM_OK), "ok");
}
END_TEST

START_TEST(arena_measures_and_aligns)
{
    sf_arena a;
    double buf[64 + 2 * SF_ARENA_REDZONE / 8];
    double *p, *q;
    int *r;
    sf_arena_measure(&a);
    ck_assert_ptr_null(sf_arena_doubles(&a, 3));
    ck_assert_ptr_null(sf_arena_ints(&a, 5));
    ck_assert_uint_eq(sf_arena_total(&a), 32 + 32 + 2 * SF_ARENA_REDZONE);
    /* a real arena hands out aligned, disjoint slices in the measured size */
    sf_arena_init(&a, buf, 64 + 2 * SF_ARENA_REDZONE);
    p = sf_arena_doubles(&a, 3);
    r = sf_arena_ints(&a, 5);
    ck_assert_ptr_eq(p, buf);
    ck_assert_ptr_eq((void *)r, (void *)((unsigned char *)buf + 32 + SF_ARENA_REDZONE));
    ck_assert_uint_eq(a.used, 64 + 2 * SF_ARENA_REDZONE);
    ck_assert_int_eq(a.exhausted, 0);
    q = sf_arena_doubles(&a, 1);
    ck_assert_ptr_null(q);
    ck_assert_int_eq(a.exhausted, 1);
}
END_TEST

START_TEST(arena_detects_overflow)
{
    sf_arena a;
    int ov = 0;
    sf_arena_measure(&a);
    sf_arena_doubles(&a, SIZE_MAX / 4);
    ck_assert_int_eq(a.overflow, 1);
    ck_assert_uint_eq(sf_arena_total(&a), SIZE_MAX);
    ck_assert_uint_eq(sf_size_mul(SIZE_MAX / 2, 3, &ov), 0);
    ck_assert_int_eq(ov, 1);
    ov = 0;
    ck_assert_uint_eq(sf_size_add(SIZE_MAX, 1, &ov), 0);
    ck_assert_int_eq(ov, 1);
    ov = 0;
    ck_assert_uint_eq(sf_size_mul3(7, 11, 13, &ov), 1001);
    ck_assert_int_eq(ov, 0);
}
END_TEST

START_TEST(workspace_check_statuses)
{
    tu_buffer b = tu_alloc(256, 0), mis = tu_alloc(256, 8);
    ck_assert_int_eq(sf_workspace_check(b.ptr, 256, 256), SUBSFM_OK);
    ck_assert_int_eq(sf_workspace_check(b.ptr, 255, 256), SUBSFM_ERR_WORKSPACE_TOO_SMALL);
    ck_assert_int_eq(sf_workspace_check(mis.ptr, 256, 256), SUBSFM_ERR_WORKSPACE_MISALIGNED);
    ck_assert_int_eq(sf_workspace_check(NULL, 256, 256), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(sf_workspace_check(b.ptr, 256, SIZE_MAX), SUBSFM_ERR_SIZE_OVERFLOW);
    tu_free(&b);
    tu_free(&mis);
}
END_TEST

START_TEST(options_adopt_older_layouts)
{
    typedef struct { size_t struct_size; int a; double b; int c; } opts_v2;
    typedef struct { size_t struct_size; int a; double b; } opts_v1;
    opts_v2 defaults = { sizeof(opts_v2), 1, 2.0, 3 }, out;
    opts_v1 old = { sizeof(opts_v1), 10, 20.0 };
    opts_v2 cur = { sizeof(opts_v2), 10, 20.0, 30 };
    size_t bogus = 3;
    ck_assert_int_eq(sf_options_adopt(&out, &defaults, sizeof out, &old, sizeof(opts_v1)), SUBSFM_OK);
    ck_assert_int_eq(out.a, 10);
    ck_assert_double_eq(out.b, 20.0);
    ck_assert_int_eq(out.c, 3); /* unknown to the old caller: default */
    ck_assert_uint_eq(out.struct_size, sizeof(opts_v2));
    ck_assert_int_eq(sf_options_adopt(&out, &defaults, sizeof out, &cur, sizeof(opts_v1)), SUBSFM_OK);
    ck_assert_int_eq(out.c, 30);
    ck_assert_int_eq(sf_options_adopt(&out, &defaults, sizeof out, &bogus, sizeof(opts_v1)),
                     SUBSFM_ERR_BAD_STRUCT_SIZE);
    bogus = sizeof(opts_v2) + 8; /* a newer layout than this library knows */
    ck_assert_int_eq(sf_options_adopt(&out, &defaults, sizeof out, &bogus, sizeof(opts_v1)),
                     SUBSFM_ERR_BAD_STRUCT_SIZE);
    ck_assert_int_eq(sf_options_adopt(&out, &defaults, sizeof out, NULL, sizeof(opts_v1)),
                     SUBSFM_ERR_NULL_POINTER);
    /* only the published sizes: one between the two layouts tears field c */
    bogus = sizeof(opts_v1) + 1; /* no layout (on i386 v1 + 4 is sizeof(opts_v2)) */
    {
        const size_t sizes[2] = { sizeof(opts_v1), sizeof(opts_v2) };
        ck_assert_int_eq(sf_options_adopt_layouts(&out, &defaults, &bogus, sizes, 2), SUBSFM_ERR_BAD_STRUCT_SIZE);
        ck_assert_int_eq(sf_options_adopt_layouts(&out, &defaults, &old, sizes, 2), SUBSFM_OK);
        ck_assert_int_eq(out.c, 3);
    }
    ck_assert_int_eq(sf_struct_check(&bogus, sizeof(opts_v1), sizeof(opts_v2)), SUBSFM_ERR_BAD_STRUCT_SIZE);
    ck_assert_int_eq(sf_struct_check(&old, sizeof(opts_v1), sizeof(opts_v2)), SUBSFM_OK);
    ck_assert_int_eq(sf_struct_check(NULL, sizeof(opts_v1), sizeof(opts_v2)), SUBSFM_ERR_NULL_POINTER);
}
END_TEST

/* G = diag(d) - J J^T, dense, for the checks below (column-major n x n). */
static void dense_dlr(double *G, const double *d, const double *J, int n, int c)
{
    int p, q, a;
    for (q = 0; q < n; ++q)
        for (p = 0; p < n; ++p) {
            double v = p == q ? d[p] : 0.0;
            for (a = 0; a < c; ++a) v -= J[p + a * n] * J[q + a * n];
            G[p + q * n] = v;
        }
}

START_TEST(dlr_smallest_eigpair_matches_the_dense_matrix)
{
    /* the projective use: no row scale, G known semi-definite (lower = 0) */
    enum { n = 30, c = 4 };
    double d[n], J[n * c], G[n * n], ev[n], z[n], lambda = -1.0, buf[256];
    double *work;
    size_t lwork = 0;
    sf_arena a;
    sf_dlr_scratch s;
    sf_dlr_matrix g;
    uint64_t seed = 9;
    sf_rng r;
    double nz = 0.0, dot = 0.0;
    int p, k;
    sf_rng_seed(&r, seed);
    for (p = 0; p < n; ++p) d[p] = 1.0 + sf_rng_uniform(&r);
    for (k = 0; k < n * c; ++k) J[k] = 0.1 * sf_rng_normal(&r);
    sf_arena_init(&a, buf, sizeof buf);
    ck_assert_int_eq(sf_dlr_scratch_layout(&a, &s, c), SUBSFM_OK);
    ck_assert_int_eq(a.exhausted, 0);
    g.n = n; g.c = c; g.d = d; g.Y = J; g.r = NULL; g.lower = 0.0; g.tolerance = 1e-14;
    ck_assert_int_eq(sf_dlr_smallest_eigpair(z, &lambda, &g, &s), SUBSFM_OK);
    dense_dlr(G, d, J, n, c);
    ck_assert_int_eq(sf_sym_eig_lwork('V', n, &lwork), SUBSFM_OK);
    work = malloc(sizeof(double) * lwork);
    ck_assert_int_eq(sf_sym_eig('V', n, G, n, ev, work, lwork), SUBSFM_OK);
    ck_assert_msg(ev[0] > 0.0 && fabs(lambda - ev[0]) < 1e-13, "lambda %g dense %g", lambda, ev[0]);
    for (p = 0; p < n; ++p) { nz += z[p] * z[p]; dot += z[p] * G[p]; }
    ck_assert_msg(fabs(fabs(dot) / sqrt(nz) - 1.0) < 1e-12, "eigenvector %g", fabs(dot) / sqrt(nz));
    {
        /* exactly singular (the noise-free case): j_1 = D z0 / |D^1/2 z0| makes
         * G z0 = 0; the root sits at the bound lambda = 0 at once */
        double z0[n], dz = 0.0;
        for (p = 0; p < n; ++p) { z0[p] = 1.0 + sf_rng_uniform(&r); dz += d[p] * z0[p] * z0[p]; }
        for (p = 0; p < n; ++p) J[p] = d[p] * z0[p] / sqrt(dz);
        for (k = n; k < n * c; ++k) J[k] = 0.0;
        ck_assert_int_eq(sf_dlr_smallest_eigpair(z, &lambda, &g, &s), SUBSFM_OK);
        ck_assert_double_eq(lambda, 0.0);
        nz = dot = dz = 0.0;
        for (p = 0; p < n; ++p) { nz += z[p] * z[p]; dot += z[p] * z0[p]; dz += z0[p] * z0[p]; }
        ck_assert_msg(fabs(fabs(dot) / sqrt(nz * dz) - 1.0) < 1e-14, "null vector");
    }
    free(work);
}
END_TEST

/* x -> A x + b with A = 0.9 I + a small skew part: the plain iteration gains
 * a factor 0.9 per step; Anderson of depth dim is exact after dim + 1 pairs. */
static void affine_map(double *gx, const double *x)
{
    static const double b[4] = { 1.0, -2.0, 0.5, 3.0 };
    gx[0] = 0.9 * x[0] + 0.05 * x[1] + b[0];
    gx[1] = -0.05 * x[0] + 0.9 * x[1] + b[1];
    gx[2] = 0.9 * x[2] + 0.02 * x[3] + b[2];
    gx[3] = -0.02 * x[2] + 0.9 * x[3] + b[3];
}

START_TEST(anderson_solves_an_affine_fixed_point)
{
    int solver;
    for (solver = SF_ANDERSON_NORMAL; solver <= SF_ANDERSON_LSTSQ; ++solver) {
        double buf[512], x[4] = { 0, 0, 0, 0 }, gx[4], out[4], err = 0.0;
        sf_arena a;
        sf_anderson an;
        int k, i;
        sf_arena_init(&a, buf, sizeof buf);
        ck_assert_int_eq(sf_anderson_layout(&a, &an, 4, 4, solver), SUBSFM_OK);
        ck_assert_int_eq(a.exhausted, 0);
        ck_assert_int_eq(sf_anderson_mix(out, &an), 0); /* nothing held */
        for (k = 0; k < 8; ++k) {
            affine_map(gx, x);
            sf_anderson_push(&an, x, gx);
            if (k == 0) ck_assert_int_eq(sf_anderson_mix(out, &an), 0); /* one pair: declines */
            if (!sf_anderson_mix(out, &an)) memcpy(out, gx, sizeof out);
            memcpy(x, out, sizeof x);
        }
        affine_map(gx, x);
        for (i = 0; i < 4; ++i) err = fmax(err, fabs(gx[i] - x[i]));
        ck_assert_msg(err < 1e-10, "solver %d residual %g", solver, err);
        ck_assert_ptr_eq(sf_anderson_newest_g(&an), an.g + (size_t)an.newest * 4);
        sf_anderson_reset(&an);
        ck_assert_ptr_null(sf_anderson_newest_g(&an));
    }
}
END_TEST

START_TEST(struct_write_keeps_the_callers_layout)
{
    typedef struct { size_t struct_size; int a; double b; int c; } rep_v2;
    typedef struct { size_t struct_size; int a; double b; } rep_v1;
    rep_v2 full = { sizeof(rep_v2), 1, 2.0, 3 }, cur = { sizeof(rep_v2), 0, 0.0, 0 };
    struct { rep_v1 r; int after; } old = { { sizeof(rep_v1), 0, 0.0 }, -5 };
    struct { size_t struct_size; unsigned char rest[24]; } torn;
    subsfm_proj_info info;
    ck_assert_int_eq(sf_struct_write(&old.r, &full, sizeof(rep_v1), sizeof(rep_v2)), SUBSFM_OK);
    ck_assert_int_eq(old.r.a, 1);
    ck_assert_double_eq(old.r.b, 2.0);
    ck_assert_uint_eq(old.r.struct_size, sizeof(rep_v1));
    ck_assert_int_eq(old.after, -5); /* nothing past the caller's layout */
    ck_assert_int_eq(sf_struct_write(&cur, &full, sizeof(rep_v1), sizeof(rep_v2)), SUBSFM_OK);
    ck_assert_int_eq(cur.c, 3);
    memset(&torn, 0x5a, sizeof torn);
    torn.struct_size = sizeof(rep_v1) + 1; /* no layout (on i386 v1 + 4 is sizeof(rep_v2)) */
    ck_assert_int_eq(sf_struct_write(&torn, &full, sizeof(rep_v1), sizeof(rep_v2)), SUBSFM_ERR_BAD_STRUCT_SIZE);
    ck_assert_int_eq(torn.rest[0], 0x5a); /* untouched */
    /* the projective info now has an initialiser like every growing struct */
    memset(&info, 0x5a, sizeof info);
    subsfm_proj_info_init(&info);
    ck_assert_uint_eq(info.struct_size, sizeof info);
    ck_assert_int_eq(info.iterations, 0);
    ck_assert_double_eq(info.depth_change, 0.0);
    subsfm_proj_info_init(NULL);
}
END_TEST

START_TEST(rng_is_deterministic_and_plausible)
{
    sf_rng r1, r2;
    double sum = 0.0, sum2 = 0.0, v[3];
    int i;
    sf_rng_seed(&r1, 42);
    sf_rng_seed(&r2, 42);
    for (i = 0; i < 100; ++i) ck_assert(sf_rng_next(&r1) == sf_rng_next(&r2));
    sf_rng_seed(&r2, 43);
    ck_assert(sf_rng_next(&r1) != sf_rng_next(&r2));
    for (i = 0; i < 20000; ++i) {
        double u = sf_rng_uniform(&r1);
        ck_assert(u >= 0.0 && u < 1.0);
    }
    for (i = 0; i < 20000; ++i) {
        double z = sf_rng_normal(&r1);
        sum += z;
        sum2 += z * z;
    }
    ck_assert_double_lt(fabs(sum / 20000.0), 0.03);
    ck_assert_double_lt(fabs(sum2 / 20000.0 - 1.0), 0.05);
    sf_rng_unit_vector3(&r1, v);
    ck_assert_double_eq_tol(sf_norm3(v), 1.0, 1e-15);
}
END_TEST

static int double_less(const void *ctx, int a, int b)
{
    const double *v = (const double *)ctx;
    return v[a] < v[b];
}

START_TEST(sort_indices_orders_without_scratch)
{
    double v[37];
    int idx[38], seen[37] = {0}, i, n;
    sf_rng r;
    sf_rng_seed(&r, 7);
    for (i = 0; i < 37; ++i) v[i] = floor(10.0 * sf_rng_uniform(&r)); /* many ties */
    idx[37] = -12345; /* past the end: untouched */
    sf_sort_indices(idx, 37, double_less, v);
    for (i = 0; i < 37; ++i) {
        ck_assert(idx[i] >= 0 && idx[i] < 37);
        seen[idx[i]]++;
        if (i > 0) ck_assert(v[idx[i - 1]] <= v[idx[i]]);
    }
    for (i = 0; i < 37; ++i) ck_assert_int_eq(seen[i], 1);
    ck_assert_int_eq(idx[37], -12345);
    for (n = 0; n <= 2; ++n) {
        idx[0] = idx[1] = -1;
        sf_sort_indices(idx, n, double_less, v);
        if (n >= 1) ck_assert_int_eq(idx[0], n == 2 && v[1] < v[0] ? 1 : 0);
        if (n == 0) ck_assert_int_eq(idx[0], -1);
    }
}
END_TEST

START_TEST(vector_helpers)
{
    const double a[5] = {1.0, -2.0, 3.0, 0.5, 4.0}, b[5] = {2.0, 1.0, -1.0, 4.0, 0.25};
    const double pos[3] = {1e-300, 2.0, 1e300}, zero[3] = {1.0, 0.0, 2.0};
    const double neg[3] = {1.0, -1e-300, 2.0};
    double inf_nan[2];
    inf_nan[0] = HUGE_VAL;
    inf_nan[1] = nan("");
    ck_assert_double_eq(sf_dot(a, b, 5), 2.0 - 2.0 - 3.0 + 2.0 + 1.0);
    ck_assert_double_eq(sf_dot(a, b, 0), 0.0);
    ck_assert_double_eq(sf_norm(a, 3), sqrt(14.0));
    ck_assert_int_eq(sf_all_positive_finite(pos, 3), 1);
    ck_assert_int_eq(sf_all_positive_finite(zero, 3), 0);
    ck_assert_int_eq(sf_all_positive_finite(neg, 3), 0);
    ck_assert_int_eq(sf_all_positive_finite(inf_nan, 1), 0);
    ck_assert_int_eq(sf_all_positive_finite(inf_nan + 1, 1), 0);
    ck_assert_int_eq(sf_all_positive_finite(zero, 1), 1);
}
END_TEST

START_TEST(rotation_exp_log_round_trip)
{
    const double ws[][3] = { { 0.3, -0.2, 0.1 }, { 1e-9, 2e-9, -1e-9 }, { 0.0, 0.0, 0.0 },
                             { 3.1, 0.2, -0.1 }, { 0.0, 3.14159265358979, 0.0 } };
    size_t k;
    for (k = 0; k < sizeof ws / sizeof ws[0]; ++k) {
        double R[9], w[3], RtR[9], I[9];
        sf_rotation_exp(R, ws[k]);
        sf_mat3_mul_at_b(RtR, R, R);
        sf_mat3_identity(I);
        ck_assert_double_lt(tu_max_abs_diff(RtR, I, 9), 1e-14);
        ck_assert_double_eq_tol(sf_mat3_det(R), 1.0, 1e-14);
        sf_rotation_log(w, R);
        ck_assert_double_lt(tu_max_abs_diff(w, ws[k], 3), 1e-9);
        ck_assert_double_eq_tol(sf_rotation_angle(R), sf_norm3(ws[k]), 1e-12);
    }
    {
        /* accuracy near zero: a 1e-10 rad rotation is resolved to 1e-6 relative */
        double w[3] = { 1e-10, 0, 0 }, R[9];
        sf_rotation_exp(R, w);
        ck_assert_double_eq_tol(sf_rotation_angle(R), 1e-10, 1e-16);
    }
}
END_TEST

START_TEST(nearest_rotation_projects)
{
    double w[3] = { 0.4, -0.7, 0.2 }, R[9], M[9], Q[9];
    int i;
    sf_rotation_exp(R, w);
    for (i = 0; i < 9; ++i) M[i] = 2.5 * R[i];
    ck_assert_int_eq(sf_nearest_rotation(Q, M), SUBSFM_OK);
    ck_assert_double_lt(tu_max_abs_diff(Q, R, 9), 1e-14);
    /* a reflection is mapped to a proper rotation */
    for (i = 0; i < 9; ++i) M[i] = R[i];
    M[6] = -M[6]; M[7] = -M[7]; M[8] = -M[8];
    ck_assert_int_eq(sf_nearest_rotation(Q, M), SUBSFM_OK);
    ck_assert_double_eq_tol(sf_mat3_det(Q), 1.0, 1e-14);
}
END_TEST

START_TEST(svd_and_qr_through_the_arena)
{
    /* A = [1 2; 3 4; 5 6] column-major; singular values known in closed form */
    double A[6] = { 1, 3, 5, 2, 4, 6 }, s[2], u[6], vt[4];
    size_t lw = 0, lq = 0, la = 0;
    double work[512], tau[2], C[3], QR[6];
    int i;
    ck_assert_int_eq(sf_svd_lwork('S', 'A', 3, 2, &lw), SUBSFM_OK);
    ck_assert(lw >= 12 && lw <= 512);
    ck_assert_int_eq(sf_svd('S', 'A', 3, 2, A, 3, s, u, 3, vt, 2, work, lw), SUBSFM_OK);
    ck_assert_double_eq_tol(s[0] * s[0] + s[1] * s[1], 91.0, 1e-12);
    ck_assert_double_eq_tol(s[0] * s[1], sqrt(24.0), 1e-12); /* det(A^T A) = 24 */
    /* too small a workspace is refused before LAPACK sees it */
    ck_assert_int_eq(sf_svd('S', 'A', 3, 2, A, 3, s, u, 3, vt, 2, work, 3), SUBSFM_ERR_INTERNAL);
    ck_assert_int_eq(sf_svd('S', 'A', 3, 2, A, 2, s, u, 3, vt, 2, work, lw), SUBSFM_ERR_INTERNAL);
    /* QR: Q^T applied to A's first column gives (r11, 0, 0) */
    for (i = 0; i < 6; ++i) QR[i] = (double[]){ 1, 3, 5, 2, 4, 6 }[i];
    ck_assert_int_eq(sf_qr_lwork(3, 2, &lq), SUBSFM_OK);
    ck_assert_int_eq(sf_qr(3, 2, QR, 3, tau, work, lq), SUBSFM_OK);
    C[0] = 1; C[1] = 3; C[2] = 5;
    ck_assert_int_eq(sf_qr_apply_lwork('L', 'T', 3, 1, 2, &la), SUBSFM_OK);
    ck_assert_int_eq(sf_qr_apply('L', 'T', 3, 1, 2, QR, 3, tau, C, 3, work, la), SUBSFM_OK);
    ck_assert_double_eq_tol(fabs(C[0]), sqrt(35.0), 1e-12);
    ck_assert_double_lt(fabs(C[1]) + fabs(C[2]), 1e-12);
}
END_TEST

START_TEST(eig_lstsq_cholesky_lu)
{
    double S[4] = { 2, 1, 1, 2 }, w[2], work[256];
    size_t lw = 0;
    double A[6] = { 1, 1, 1, 0, 1, 2 }, b[3] = { 1, 2, 3 };
    double P[4] = { 4, 2, 2, 3 }, rhs[2] = { 2, 1 }, G[4] = { 0, 1, 1, 0 }, g[2] = { 3, 5 };
    int ipiv[2];
    ck_assert_int_eq(sf_sym_eig_lwork('V', 2, &lw), SUBSFM_OK);
    ck_assert_int_eq(sf_sym_eig('V', 2, S, 2, w, work, lw), SUBSFM_OK);
    ck_assert_double_eq_tol(w[0], 1.0, 1e-14);
    ck_assert_double_eq_tol(w[1], 3.0, 1e-14);
    /* fit y = c0 + c1 t through (0,1), (1,2), (2,3): c = (1, 1) */
    ck_assert_int_eq(sf_lstsq_lwork(3, 2, 1, &lw), SUBSFM_OK);
    ck_assert_int_eq(sf_lstsq(3, 2, 1, A, 3, b, 3, work, lw), SUBSFM_OK);
    ck_assert_double_eq_tol(b[0], 1.0, 1e-14);
    ck_assert_double_eq_tol(b[1], 1.0, 1e-14);
    ck_assert_int_eq(sf_cholesky(2, P, 2), SUBSFM_OK);
    ck_assert_int_eq(sf_cholesky_solve(2, 1, P, 2, rhs, 2), SUBSFM_OK);
    ck_assert_double_eq_tol(4 * rhs[0] + 2 * rhs[1], 2.0, 1e-14);
    ck_assert_double_eq_tol(2 * rhs[0] + 3 * rhs[1], 1.0, 1e-14);
    {
        double N[4] = { 1, 2, 2, 1 };
        ck_assert_int_eq(sf_cholesky(2, N, 2), SUBSFM_ERR_RANK_DEFICIENT);
    }
    ck_assert_int_eq(sf_lu_solve(2, 1, G, 2, ipiv, g, 2), SUBSFM_OK);
    ck_assert_double_eq_tol(g[0], 5.0, 1e-14);
    ck_assert_double_eq_tol(g[1], 3.0, 1e-14);
    {
        double Z[4] = { 1, 2, 2, 4 }, z[2] = { 1, 1 };
        ck_assert_int_eq(sf_lu_solve(2, 1, Z, 2, ipiv, z, 2), SUBSFM_ERR_RANK_DEFICIENT);
    }
}
END_TEST


/* A = B B^T + n I for a seeded B, at sizes on both sides of SF_SMALL_CHOLESKY
 * (the plain loop and dpotrf): L L^T reproduces A, the solve its right-hand
 * side; only the lower triangle is read (the upper holds garbage); a matrix
 * that is not positive definite, or holds a NaN, is RANK_DEFICIENT. */
START_TEST(cholesky_small_and_lapack_agree_with_the_matrix)
{
    static double A[80 * 80], F[80 * 80], x[2 * 80], r[80];
    const int sizes[5] = { 1, 3, 17, SF_SMALL_CHOLESKY, 80 };
    sf_rng rng;
    int t, i, j, k;
    sf_rng_seed(&rng, 7);
    for (t = 0; t < 5; ++t) {
        const int n = sizes[t];
        double err = 0.0, res = 0.0, scale = 0.0;
        for (j = 0; j < n; ++j)
            for (i = 0; i < n; ++i) F[i + j * n] = sf_rng_uniform(&rng) - 0.5;
        for (j = 0; j < n; ++j)
            for (i = 0; i < n; ++i) {
                double s = i == j ? n : 0.0;
                for (k = 0; k < n; ++k) s += F[i + k * n] * F[j + k * n];
                A[i + j * n] = s;
                if (fabs(s) > scale) scale = fabs(s);
            }
        memcpy(F, A, sizeof(double) * n * n);
        for (j = 1; j < n; ++j)
            for (i = 0; i < j; ++i) F[i + j * n] = 1e300; /* upper: never read */
        ck_assert_int_eq(sf_cholesky(n, F, n), SUBSFM_OK);
        for (j = 0; j < n; ++j)
            for (i = j; i < n; ++i) {
                double s = 0.0;
                for (k = 0; k <= j; ++k) s += F[i + k * n] * F[j + k * n];
                if (fabs(s - A[i + j * n]) > err) err = fabs(s - A[i + j * n]);
            }
        ck_assert_double_lt(err, 1e-14 * scale * n);
        for (i = 0; i < 2 * n; ++i) x[i] = sf_rng_uniform(&rng);
        memcpy(r, x, sizeof(double) * n); /* right-hand side 0 */
        ck_assert_int_eq(sf_cholesky_solve(n, 2, F, n, x, n), SUBSFM_OK);
        for (i = 0; i < n; ++i) {
            double s = 0.0;
            for (k = 0; k < n; ++k) s += A[i + k * n] * x[k];
            if (fabs(s - r[i]) > res) res = fabs(s - r[i]);
        }
        ck_assert_double_lt(res, 1e-13 * n);
        memcpy(F, A, sizeof(double) * n * n);
        F[(n - 1) + (n - 1) * n] = -1.0 - scale * n; /* the last pivot negative */
        ck_assert_int_eq(sf_cholesky(n, F, n), SUBSFM_ERR_RANK_DEFICIENT);
        memcpy(F, A, sizeof(double) * n * n);
        F[n - 1] = NAN; /* a NaN in the first column */
        ck_assert_int_eq(sf_cholesky(n, F, n), SUBSFM_ERR_RANK_DEFICIENT);
    }
}
END_TEST

/* The small paths of sf_sym_eig (Jacobi, n <= SF_SMALL_EIG) and sf_lstsq
 * (Householder, n <= SF_SMALL_LSTSQ) against the defining equations, beside
 * the LAPACK paths just above those sizes: A V = V diag(w) with w ascending
 * and V orthonormal (a repeated eigenvalue, a zero matrix, a diagonal one
 * included); the least-squares normal equations A^T (A x - b) = 0; an
 * exactly zero column is RANK_DEFICIENT. */
static void check_eigen(int n, const double *A)
{
    double V[36], w[6], work[64];
    int i, j, k;
    memcpy(V, A, sizeof(double) * n * n);
    ck_assert_int_eq(sf_sym_eig('V', n, V, n, w, work, 64), SUBSFM_OK);
    for (j = 0; j + 1 < n; ++j) ck_assert(w[j] <= w[j + 1]);
    for (j = 0; j < n; ++j)
        for (i = 0; i < n; ++i) {
            double av = 0.0, vv = 0.0;
            for (k = 0; k < n; ++k) {
                av += A[i + k * n] * V[k + j * n];
                vv += V[k + i * n] * V[k + j * n];
            }
            ck_assert_double_lt(fabs(av - w[j] * V[i + j * n]), 1e-14 * (1.0 + fabs(w[n - 1]) + fabs(w[0])));
            ck_assert_double_lt(fabs(vv - (i == j ? 1.0 : 0.0)), 1e-14);
        }
}

START_TEST(small_eigen_and_least_squares_paths)
{
    double A[36], M[40 * 5], x[40], r[40], work[256];
    sf_rng rng;
    int n, i, j, k, m = 37;
    sf_rng_seed(&rng, 11);
    for (n = 1; n <= 6; ++n) { /* Jacobi up to SF_SMALL_EIG, dsyev above */
        for (j = 0; j < n; ++j)
            for (i = 0; i <= j; ++i) A[i + j * n] = A[j + i * n] = sf_rng_uniform(&rng) - 0.5;
        check_eigen(n, A);
    }
    memset(A, 0, sizeof A);
    check_eigen(3, A); /* zero */
    A[0] = 2.0; A[4] = 2.0; A[8] = -1.0; /* diagonal, a repeated eigenvalue */
    check_eigen(3, A);
    {
        const double R[9] = { 0.36, 0.48, -0.8, -0.8, 0.6, 0.0, 0.48, 0.64, 0.6 }; /* a rotation */
        for (j = 0; j < 3; ++j) /* R diag(1, 1, 4) R^T */
            for (i = 0; i < 3; ++i) {
                double s = 0.0;
                for (k = 0; k < 3; ++k) s += R[i + 3 * k] * R[j + 3 * k] * (k == 2 ? 4.0 : 1.0);
                A[i + 3 * j] = s;
            }
        check_eigen(3, A);
    }
    for (n = 1; n <= 5; ++n) { /* Householder up to SF_SMALL_LSTSQ, dgels above */
        double Mc[40 * 5];
        size_t lw = 0;
        for (i = 0; i < m * n; ++i) M[i] = sf_rng_uniform(&rng) - 0.5;
        for (i = 0; i < m; ++i) x[i] = r[i] = sf_rng_uniform(&rng); /* b, kept in r */
        memcpy(Mc, M, sizeof(double) * m * n);
        ck_assert_int_eq(sf_lstsq_lwork(m, n, 1, &lw), SUBSFM_OK);
        ck_assert(lw <= 256);
        ck_assert_int_eq(sf_lstsq(m, n, 1, Mc, m, x, m, work, lw), SUBSFM_OK);
        for (j = 0; j < n; ++j) {
            double g = 0.0;
            for (i = 0; i < m; ++i) {
                double ax = 0.0;
                for (k = 0; k < n; ++k) ax += M[i + k * m] * x[k];
                g += M[i + j * m] * (ax - r[i]);
            }
            ck_assert_double_lt(fabs(g), 1e-13);
        }
        memcpy(Mc, M, sizeof(double) * m * n);
        for (i = 0; i < m; ++i) Mc[i + (n - 1) * m] = 0.0; /* the last column zero */
        ck_assert_int_eq(sf_lstsq(m, n, 1, Mc, m, x, m, work, lw), SUBSFM_ERR_RANK_DEFICIENT);
    }
}
END_TEST

#ifndef SUBSFM_ASAN
START_TEST(lapack_layer_allocates_nothing)
{
    /* The allocation counter sees the process's mallocs: prove it works, then
     * that an SVD and a QR through the layer (after a warm-up) make none. */
    double A[12], s[3], u[12], vt[9], work[512], tau[3];
    size_t lw = 0;
    int i, round;
    void *p;
    ac_reset();
    p = malloc(16);
    free(p);
    ck_assert_int_eq(ac_count(), 1);
    ck_assert_int_eq(sf_svd_lwork('S', 'S', 4, 3, &lw), SUBSFM_OK);
    /* No Check assertion between ac_reset() and ac_count(): Check allocates. */
    for (round = 0; round < 2; ++round) {
        subsfm_status st_svd, st_qr;
        long count;
        for (i = 0; i < 12; ++i) A[i] = sin(1.0 + i * i);
        ac_reset();
        st_svd = sf_svd('S', 'S', 4, 3, A, 4, s, u, 4, vt, 3, work, lw);
        st_qr = sf_qr(4, 3, u, 4, tau, work, 512);
        count = ac_count();
        ck_assert_int_eq(st_svd, SUBSFM_OK);
        ck_assert_int_eq(st_qr, SUBSFM_OK);
        if (round == 1) ck_assert_int_eq(count, 0);
    }
}
END_TEST
#endif

#if defined(__SANITIZE_ADDRESS__)
/* make check-asan: one double written past a region carved from an exact-size
 * workspace lands in the poisoned redzone before the next region (it stays
 * inside the caller's buffer, where ASan alone would see nothing). Check runs
 * the test in a child process, which ASan must end with its exit code 1
 * (tcase_add_exit_test below); returning normally fails the test. */
START_TEST(arena_redzone_catches_an_overrun_inside_the_workspace)
{
    sf_arena m, a;
    tu_buffer b;
    volatile double *first, *second;
    sf_arena_measure(&m);
    sf_arena_doubles(&m, 4);
    sf_arena_doubles(&m, 4);
    b = tu_alloc(sf_arena_total(&m), 0);
    sf_arena_init_guarded(&a, b.ptr, b.size);
    first = sf_arena_doubles(&a, 4);
    second = sf_arena_doubles(&a, 4);
    second[3] = 2.0; /* inside: fine */
    first[3] = 1.0;
    first[4] = 1.0;  /* one double past the region: ASan stops here */
    tu_free(&b);
}
END_TEST

START_TEST(guarded_arena_returns_the_buffer_unpoisoned)
{
    sf_arena a;
    tu_buffer b = tu_alloc(4096, 0);
    sf_arena_init_guarded(&a, b.ptr, b.size);
    ck_assert_ptr_nonnull(sf_arena_doubles(&a, 5));
    sf_arena_release(&a);
    memset(b.ptr, 0, b.size); /* the caller may use every byte again */
    tu_free(&b);
}
END_TEST
#endif

static Suite *core_suite(void)
{
    Suite *s = suite_create("core");
    TCase *tc = tcase_create("core");
    tcase_add_test(tc, version_macro_matches_runtime);
    tcase_add_test(tc, every_status_has_a_distinct_text);
    tcase_add_test(tc, arena_measures_and_aligns);
    tcase_add_test(tc, arena_detects_overflow);
    tcase_add_test(tc, workspace_check_statuses);
    tcase_add_test(tc, options_adopt_older_layouts);
    tcase_add_test(tc, rng_is_deterministic_and_plausible);
    tcase_add_test(tc, dlr_smallest_eigpair_matches_the_dense_matrix);
    tcase_add_test(tc, anderson_solves_an_affine_fixed_point);
    tcase_add_test(tc, struct_write_keeps_the_callers_layout);
    tcase_add_test(tc, vector_helpers);
    tcase_add_test(tc, sort_indices_orders_without_scratch);
    tcase_add_test(tc, rotation_exp_log_round_trip);
    tcase_add_test(tc, nearest_rotation_projects);
    tcase_add_test(tc, svd_and_qr_through_the_arena);
    tcase_add_test(tc, eig_lstsq_cholesky_lu);
    tcase_add_test(tc, cholesky_small_and_lapack_agree_with_the_matrix);
    tcase_add_test(tc, small_eigen_and_least_squares_paths);
#if defined(__SANITIZE_ADDRESS__)
    tcase_add_exit_test(tc, arena_redzone_catches_an_overrun_inside_the_workspace, 1);
    tcase_add_test(tc, guarded_arena_returns_the_buffer_unpoisoned);
#endif
#ifndef SUBSFM_ASAN
    tcase_add_test(tc, lapack_layer_allocates_nothing);
#endif
    suite_add_tcase(s, tc);
    return s;
}

int main(void) { return tu_run_suite(core_suite()); }
