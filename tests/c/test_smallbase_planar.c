/* test_smallbase_planar.c - Check suite "smallbase-planar": the planar-motion
 * steps of paper 000 section 3 (src/smallbase/planar.c) on exact rank-2
 * displacement data, and the planar methods through the public solver. */
#include "testutil.h"
#include "core/core.h"
#include "core/linalg.h"
#include "smallbase/planar.h"
#include "smallbase/sb_internal.h"
#include <math.h>

#define NP 20
#define NF 8

/* A planar scene of paper 000 Table 1 (depths 100-400, 90 degree field of
 * view) reduced to what a step sees: x0, true z, T (3 x NF-1), normal. */
typedef struct toy_scene {
    double x0[NP * 2], z[NP], T[3 * (NF - 1)], normal[3];
} toy_scene;

static void toy_scene_draw(toy_scene *s, uint64_t seed, double tau, const double *normal_or_null)
{
    sf_rng r;
    double e1[3], e2[3], t[3], zmin = HUGE_VAL, tmax = 0.0, n;
    int p, i, k;
    sf_rng_seed(&r, seed);
    for (p = 0; p < NP; ++p) {
        double Z = sf_rng_uniform_in(&r, 100.0, 400.0);
        s->x0[2 * p] = sf_rng_uniform_in(&r, -1.0, 1.0);
        s->x0[2 * p + 1] = sf_rng_uniform_in(&r, -1.0, 1.0);
        s->z[p] = 1.0 / Z;
        if (Z < zmin) zmin = Z;
    }
    if (normal_or_null) {
        n = sf_norm3(normal_or_null);
        for (k = 0; k < 3; ++k) s->normal[k] = normal_or_null[k] / n;
    } else {
        sf_rng_unit_vector3(&r, s->normal);
    }
    sf_rng_unit_vector3(&r, t);
    sf_cross3(e1, s->normal, t);
    n = sf_norm3(e1);
    for (k = 0; k < 3; ++k) e1[k] /= n;
    sf_cross3(e2, s->normal, e1);
    for (i = 0; i < NF - 1; ++i) {
        double c1 = sf_rng_normal(&r), c2 = sf_rng_normal(&r), len;
        for (k = 0; k < 3; ++k) s->T[3 * i + k] = c1 * e1[k] + c2 * e2[k];
        len = sf_norm3(s->T + 3 * i);
        if (len > tmax) tmax = len;
    }
    for (i = 0; i < 3 * (NF - 1); ++i) s->T[i] *= tau * zmin / tmax;
}

/* Exact D = Phi(z) T (eq. (2) without rotation and with the correction),
 * S_full = H^T S and M from the SVD of (I - P_Psi) D. */
static void toy_factor(double *S_full, double *M, const toy_scene *s)
{
    double D[2 * NP * (NF - 1)], psi[2 * NP * 3], tau[3], work[4096], sv[NF], vt[(NF - 1) * (NF - 1)];
    double U[2 * NP * (NF - 1)];
    int p, i, j, n2 = 2 * NP;
    for (i = 0; i < NF - 1; ++i)
        for (p = 0; p < NP; ++p) {
            const double *T = s->T + 3 * i;
            D[p + i * n2] = (-T[0] + s->x0[2 * p] * T[2]) * s->z[p];
            D[NP + p + i * n2] = (-T[1] + s->x0[2 * p + 1] * T[2]) * s->z[p];
        }
    for (p = 0; p < NP; ++p) {
        double x = s->x0[2 * p], y = s->x0[2 * p + 1];
        psi[p] = -x * y; psi[p + n2] = 1 + x * x; psi[p + 2 * n2] = -y;
        psi[NP + p] = -(1 + y * y); psi[NP + p + n2] = x * y; psi[NP + p + 2 * n2] = x;
    }
    ck_assert_int_eq(sf_qr(n2, 3, psi, n2, tau, work, 4096), SUBSFM_OK);
    ck_assert_int_eq(sf_qr_apply('L', 'T', n2, NF - 1, 3, psi, n2, tau, D, n2, work, 4096), SUBSFM_OK);
    for (i = 0; i < NF - 1; ++i) D[i * n2] = D[1 + i * n2] = D[2 + i * n2] = 0.0;
    ck_assert_int_eq(sf_qr_apply('L', 'N', n2, NF - 1, 3, psi, n2, tau, D, n2, work, 4096), SUBSFM_OK);
    ck_assert_int_eq(sf_svd('S', 'S', n2, NF - 1, D, n2, sv, U, n2, vt, NF - 1, work, 4096), SUBSFM_OK);
    ck_assert(sv[2] < 1e-13 * sv[0]); /* planar: rank 2 */
    for (j = 0; j < 2; ++j) {
        for (p = 0; p < n2; ++p) S_full[p + j * n2] = U[p + j * n2] * sv[j];
        for (i = 0; i < NF - 1; ++i) M[i + j * (NF - 1)] = vt[j + i * (NF - 1)];
    }
}

/* Angle between two n-vectors, accurate near zero: 2 asin(|a^ - b^| / 2). */
static double angle_deg(const double *a, const double *b, int n)
{
    double na = 0, nb = 0, d = 0;
    int i;
    for (i = 0; i < n; ++i) { na += a[i] * a[i]; nb += b[i] * b[i]; }
    na = sqrt(na); nb = sqrt(nb);
    for (i = 0; i < n; ++i) { double e = a[i] / na - b[i] / nb; d += e * e; }
    return 2.0 * asin(sqrt(d) / 2.0 > 1.0 ? 1.0 : sqrt(d) / 2.0) * 180.0 / 3.14159265358979323846;
}

static void run_step(int method, uint64_t seed, const double *normal, double tol_deg)
{
    toy_scene s;
    double S_full[2 * NP * 2], S_copy[2 * NP * 2], x_copy[2 * NP], M[(NF - 1) * 2], z[NP], A[6], nrm[3], T[3 * (NF - 1)];
    double xs[NP], ys[NP], qr[2 * NP * 3], qtau[3], q1[2 * NP * 3], work[1024];
    sf_planar_params prm;
    sf_planar_state st;
    sf_planar_ws ws;
    sf_arena a;
    tu_buffer buf;
    size_t need;
    int i, k, it;
    toy_scene_draw(&s, seed, 0.15, normal);
    toy_factor(S_full, M, &s);
    for (i = 0; i < NP; ++i) { xs[i] = s.x0[2 * i]; ys[i] = s.x0[2 * i + 1]; }
    ck_assert_int_eq(sf_sb_annihilator_factor(qr, qtau, q1, xs, ys, NP, work, 1024), SUBSFM_OK);
    prm.method = method;
    prm.m = 3;
    prm.alpha = 37.0 * 3.14159265358979323846 / 180.0;
    memcpy(prm.known_normal, s.normal, sizeof prm.known_normal);
    sf_arena_measure(&a);
    sf_planar_layout(&a, NP, method, &ws);
    need = sf_arena_total(&a);
    buf = tu_alloc(need, 0);
    sf_arena_init(&a, buf.ptr, need);
    sf_planar_layout(&a, NP, method, &ws);
    ck_assert_int_eq(a.exhausted, 0);
    sf_planar_state_init(&st, 7);
    memcpy(S_copy, S_full, sizeof S_copy);
    memcpy(x_copy, s.x0, sizeof x_copy);
    /* two calls: the first starts from no normal, the second from the first's */
    for (it = 0; it < 2; ++it) {
        double err_z, err_t, err_n;
        ck_assert_int_eq(sf_planar_step(z, A, nrm, xs, ys, NP, qr, qtau, S_full, &prm, &st, &ws), SUBSFM_OK);
        for (i = 0; i < NF - 1; ++i)
            for (k = 0; k < 3; ++k) T[3 * i + k] = A[k] * M[i] + A[3 + k] * M[i + NF - 1];
        err_z = angle_deg(z, s.z, NP);
        err_t = angle_deg(T, s.T, 3 * (NF - 1));
        {
            double neg[3] = { -nrm[0], -nrm[1], -nrm[2] }, e1 = angle_deg(nrm, s.normal, 3);
            double e2 = angle_deg(neg, s.normal, 3);
            err_n = e1 < e2 ? e1 : e2; /* sign-free, accurate near 0 for either sign */
        }
        ck_assert_msg(err_z < tol_deg && err_t < tol_deg && err_n < tol_deg,
                      "method %d seed %d call %d: z %g T %g normal %g deg", method, (int)seed, it, err_z,
                      err_t, err_n);
        ck_assert_double_eq_tol(sf_norm3(nrm), 1.0, 1e-14);
    }
    /* the inputs are not modified */
    ck_assert(tu_max_abs_diff(S_copy, S_full, 2 * NP * 2) == 0.0);
    ck_assert(tu_max_abs_diff(x_copy, s.x0, 2 * NP) == 0.0);
    tu_free(&buf);
}

START_TEST(steps_recover_exact_planar_data)
{
    int method;
    uint64_t seed;
    for (method = SF_PLANAR_SINGLE_B; method <= SF_PLANAR_KNOWN_NORMAL; ++method)
        for (seed = 1; seed <= 10; ++seed) run_step(method, seed, NULL, 1e-9);
}
END_TEST

START_TEST(intersection_handles_zero_normal_components)
{
    /* pi along Z (pi_x = pi_y = 0) and in the X-Y plane (pi_z = 0) */
    const double nz[3] = { 0, 0, 1 }, nxy[3] = { 0.6, 0.8, 0 }, ny[3] = { 0, 1, 0 };
    uint64_t seed;
    for (seed = 1; seed <= 3; ++seed) {
        run_step(SF_PLANAR_INTERSECTION, seed, nz, 1e-8);
        run_step(SF_PLANAR_INTERSECTION, seed, nxy, 1e-8);
        run_step(SF_PLANAR_INTERSECTION, seed, ny, 1e-8);
        run_step(SF_PLANAR_HYBRID, seed, ny, 1e-8);
        run_step(SF_PLANAR_SINGLE_B, seed, ny, 1e-8);
    }
}
END_TEST

static Suite *planar_suite(void)
{
    Suite *s = suite_create("smallbase-planar");
    TCase *tc = tcase_create("steps");
    tcase_add_test(tc, steps_recover_exact_planar_data);
    tcase_add_test(tc, intersection_handles_zero_normal_components);
    suite_add_tcase(s, tc);
    return s;
}

int main(void) { return tu_run_suite(planar_suite()); }
