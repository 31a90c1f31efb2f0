/* test_smallbase_planar.c - Check suite "smallbase-planar": the planar-motion
 * steps of paper 000 section 3 (src/smallbase/planar_steps.c) on exact rank-2
 * displacement data, and the planar methods through the public solver. */
#include "testutil.h"
#include "sb_scene_util.h"
#include "core/core.h"
#include "core/linalg.h"
#include "smallbase/planar.h"
#include "smallbase/sb_internal.h"
#include <math.h>
#ifndef SUBSFM_ASAN
#include "alloc_count.h"
#endif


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
    prm.axis = -1;
    prm.alpha = 37.0 * 3.14159265358979323846 / 180.0;
    memcpy(prm.known_normal, s.normal, sizeof prm.known_normal);
    sf_arena_measure(&a);
    sf_planar_layout(&a, NP, method, 3, &ws);
    need = sf_arena_total(&a);
    buf = tu_alloc(need, 0);
    sf_arena_init(&a, buf.ptr, need);
    sf_planar_layout(&a, NP, method, 3, &ws);
    ck_assert_int_eq(a.exhausted, 0);
    sf_planar_state_init(&st, 7);
    memcpy(S_copy, S_full, sizeof S_copy);
    memcpy(x_copy, s.x0, sizeof x_copy);
    /* two calls: the first starts from no normal, the second from the first's */
    for (it = 0; it < 2; ++it) {
        double err_z, err_t, err_n;
        ck_assert_int_eq(sf_planar_solve_system(z, A, nrm, xs, ys, NP, qr, qtau, S_full, &prm, &st, &ws), SUBSFM_OK);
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


/* ---- the planar methods through subsfm_sb_solve ----------------------------------- */

static void solve(solved *out, const double *x, int nf, int np, const subsfm_sb_options *o)
{
    size_t bytes = 0;
    tu_buffer ws;
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, nf, np, o), SUBSFM_OK);
    ws = tu_alloc(bytes, 0);
    subsfm_sb_report_init(&out->rep);
    out->status = subsfm_sb_solve(out->R, out->T, out->Z, &out->rep, x, nf, np, NULL, o, ws.ptr, bytes);
    tu_free(&ws);
}

/* The status of a solve whose workspace is sized for the default options
 * (so that options the size query rejects reach the solver). */
static int solve_status_default_size(const double *x, const subsfm_sb_options *o)
{
    double R[NF * 9], T[NF * 3], Z[NP];
    size_t bytes = 0;
    tu_buffer ws;
    subsfm_sb_options d;
    int st;
    subsfm_sb_options_init(&d);
    d.select = 0;   /* the paper's detection path (the default solve needs more) */
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, NF, NP, &d), SUBSFM_OK);
    ws = tu_alloc(bytes, 0);
    st = subsfm_sb_solve(R, T, Z, NULL, x, NF, NP, NULL, o, ws.ptr, bytes);
    tu_free(&ws);
    return st;
}

/* rotation, translation, depth and normal errors in degrees */
static double max_error(double e[4], const scene *s, const solved *r)
{
    ck_assert_int_eq(subsfm_rotation_error_mean(&e[0], s->R, r->R, NF), SUBSFM_OK);
    ck_assert_int_eq(subsfm_translation_error(&e[1], s->T, r->T, NF), SUBSFM_OK);
    ck_assert_int_eq(subsfm_depth_error(&e[2], s->Z, r->Z, NP), SUBSFM_OK);
    ck_assert_int_eq(subsfm_normal_error(&e[3], s->normal, r->rep.normal), SUBSFM_OK);
    return fmax(fmax(e[0], e[1]), fmax(e[2], e[3]));
}

static const int planar_methods[4] = { SUBSFM_SB_METHOD_SINGLE_B, SUBSFM_SB_METHOD_MULTIPLE_B,
                                       SUBSFM_SB_METHOD_INTERSECTION, SUBSFM_SB_METHOD_HYBRID };

/* The documented sign rule: unit, largest-magnitude component positive. */
static void assert_normal_convention(const double n[3])
{
    int k, kmax = 0;
    ck_assert_double_eq_tol(sf_norm3(n), 1.0, 1e-12);
    for (k = 1; k < 3; ++k)
        if (fabs(n[k]) > fabs(n[kmax])) kmax = k;
    ck_assert(n[kmax] > 0.0);
}

START_TEST(planar_methods_noise_free_are_exact)
{
    /* paper 000 Table 1 scenes, tau across 0.1-0.6, with the correction and the
     * default refit: every method recovers R, T, Z and the normal */
    int mi, seed;
    for (mi = 0; mi < 4; ++mi)
        for (seed = 0; seed < 11; ++seed) {
            subsfm_sb_options o;
            scene s;
            solved r;
            double e[4], tau = 0.1 + 0.05 * seed;
            subsfm_sb_options_init(&o);
            o.method = planar_methods[mi];
            make_scene(&s, SUBSFM_MOTION_PLANAR, tau, tau, 0.0, 500 + seed);
            solve(&r, s.x, NF, NP, &o);
            ck_assert_msg(r.status == SUBSFM_OK, "method %d seed %d status %d", o.method, seed, r.status);
            ck_assert_msg(max_error(e, &s, &r) < 1e-6, "method %d tau %.2f errors %g %g %g %g", o.method,
                          tau, e[0], e[1], e[2], e[3]);
            ck_assert_int_eq(r.rep.motion, SUBSFM_MOTION_PLANAR);
            ck_assert_int_eq(r.rep.method, o.method);
            ck_assert_int_eq(r.rep.converged, 1);
            assert_normal_convention(r.rep.normal);
        }
}
END_TEST

START_TEST(paper_iteration_without_refit_is_exact)
{
    /* refit_steps = 0: the paper's linear steps alone (with the correction)
     * still converge to the exact answer at small and medium tau */
    int mi, seed;
    for (mi = 1; mi < 4; ++mi)
        for (seed = 0; seed < 6; ++seed) {
            subsfm_sb_options o;
            scene s;
            solved r;
            double e[4], tau = 0.1 + 0.05 * seed;
            subsfm_sb_options_init(&o);
            o.method = planar_methods[mi];
            o.refit_steps = 0;
            make_scene(&s, SUBSFM_MOTION_PLANAR, tau, tau, 0.0, 600 + seed);
            solve(&r, s.x, NF, NP, &o);
            ck_assert_msg(r.status == SUBSFM_OK, "method %d seed %d status %d", o.method, seed, r.status);
            ck_assert_msg(max_error(e, &s, &r) < 1e-6, "method %d tau %.2f errors %g %g %g %g", o.method,
                          tau, e[0], e[1], e[2], e[3]);
        }
}
END_TEST

START_TEST(known_normal_fixes_the_plane)
{
    int seed;
    for (seed = 0; seed < 6; ++seed) {
        subsfm_sb_options o;
        scene s;
        solved r;
        double e[4], scaled[3];
        int k;
        make_scene(&s, SUBSFM_MOTION_PLANAR, 0.1, 0.5, 0.0, 700 + seed);
        subsfm_sb_options_init(&o);
        o.method = SUBSFM_SB_METHOD_HYBRID;
        o.use_known_normal = 1;
        for (k = 0; k < 3; ++k) o.known_normal[k] = -3.0 * s.normal[k]; /* any length and sign */
        solve(&r, s.x, NF, NP, &o);
        ck_assert_int_eq(r.status, SUBSFM_OK);
        ck_assert(max_error(e, &s, &r) < 1e-6);
        /* the reported normal is the given one, unit, with the sign rule */
        for (k = 0; k < 3; ++k) scaled[k] = s.normal[k];
        assert_normal_convention(r.rep.normal);
        ck_assert(fabs(fabs(sf_dot3(r.rep.normal, scaled)) - 1.0) < 1e-12);
    }
}
END_TEST

START_TEST(auto_uses_hybrid_for_planar_motion)
{
    int seed, planar = 0;
    for (seed = 0; seed < 10; ++seed) {
        subsfm_sb_options o;
        scene s;
        solved r;
        double e[4];
        subsfm_sb_options_init(&o);
        o.select = 0;   /* the paper's detection path (test_smallbase_select.c: the default) */
        make_scene(&s, SUBSFM_MOTION_PLANAR, 0.2, 0.3, 0.0, 800 + seed);
        solve(&r, s.x, NF, NP, &o);
        ck_assert_int_eq(r.status, SUBSFM_OK);
        if (r.rep.motion == SUBSFM_MOTION_PLANAR) {
            ++planar;
            ck_assert_int_eq(r.rep.method, SUBSFM_SB_METHOD_HYBRID);
            ck_assert(max_error(e, &s, &r) < 1e-6);
            /* the noise level reported is the planar answer's (noise-free: the
             * 1e-7 s1 floor of sf_sb_noise_level), not that of a linear
             * re-check it fits without (sb_select.c; that was 2e-5 here) */
            ck_assert(r.rep.noise_level <= 1.001e-7 * r.rep.singular_values[0]);
        }
    }
    ck_assert_int_ge(planar, 9);
}
END_TEST

START_TEST(planar_methods_on_general_motion)
{
    /* section 3.4: on non-planar motion a planar method still answers,
     * finite, with rotations close to the truth (the third direction is lost) */
    int mi, seed;
    for (mi = 0; mi < 4; ++mi)
        for (seed = 0; seed < 4; ++seed) {
            subsfm_sb_options o;
            scene s;
            solved r;
            double e;
            subsfm_sb_options_init(&o);
            o.method = planar_methods[mi];
            make_scene(&s, SUBSFM_MOTION_GENERAL, 0.1, 0.2, 0.0, 900 + seed);
            solve(&r, s.x, NF, NP, &o);
            ck_assert_msg(r.status >= 0, "method %d seed %d status %d", o.method, seed, r.status);
            ck_assert(sf_all_finite(r.R, NF * 9) && sf_all_finite(r.T, NF * 3) && sf_all_finite(r.Z, NP));
            ck_assert_int_eq(subsfm_rotation_error_mean(&e, s.R, r.R, NF), SUBSFM_OK);
            ck_assert_msg(e < 2.0, "method %d seed %d rotation error %g", o.method, seed, e);
        }
}
END_TEST

START_TEST(degenerate_planar_inputs_never_give_nan)
{
    /* collinear translations inside the plane, and pure rotation: a status or
     * a finite answer, never NaN with a non-negative status */
    int mi, kind;
    for (kind = 0; kind < 2; ++kind)
        for (mi = 0; mi < 4; ++mi) {
            subsfm_sb_options o;
            scene s;
            solved r;
            subsfm_sb_options_init(&o);
            o.method = planar_methods[mi];
            make_scene(&s, SUBSFM_MOTION_LINEAR, 0.2, 0.3, 0.0, 1000 + mi);
            if (kind == 1) {
                /* pure rotation: every frame sees the frame-0 rays rotated */
                int i, p;
                for (i = 1; i < NF; ++i)
                    for (p = 0; p < NP; ++p) {
                        double X[3] = { s.x[2 * p], s.x[2 * p + 1], 1.0 }, Y[3];
                        sf_mat3_apply(Y, s.R + 9 * i, X);
                        s.x[(i * NP + p) * 2] = Y[0] / Y[2];
                        s.x[(i * NP + p) * 2 + 1] = Y[1] / Y[2];
                    }
            }
            solve(&r, s.x, NF, NP, &o);
            if (r.status >= 0) {
                ck_assert_msg(sf_all_finite(r.R, NF * 9) && sf_all_finite(r.T, NF * 3) &&
                                  sf_all_finite(r.Z, NP) && sf_all_finite(r.rep.normal, 3),
                              "kind %d method %d: NaN with status %d", kind, o.method, r.status);
            } else {
                ck_assert_msg(r.status == SUBSFM_ERR_DEGENERATE || r.status == SUBSFM_ERR_RANK_DEFICIENT ||
                                  r.status == SUBSFM_ERR_NO_CONVERGENCE || r.status == SUBSFM_ERR_NO_MOTION,
                              "kind %d method %d status %d", kind, o.method, r.status);
            }
        }
}
END_TEST

START_TEST(planar_sizes_options_and_workspace)
{
    subsfm_sb_options o;
    scene s;
    solved r;
    size_t bytes = 0;
    tu_buffer ws;
    int mi;
    make_scene(&s, SUBSFM_MOTION_PLANAR, 0.1, 0.2, 1.0, 1100);
    /* hybrid, 20 points x 8 frames: at most 64 KiB */
    subsfm_sb_options_init(&o);
    o.method = SUBSFM_SB_METHOD_HYBRID;
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, NF, NP, &o), SUBSFM_OK);
    ck_assert_uint_le(bytes, 65536);
    ws = tu_alloc(bytes, 0);
    ck_assert_int_eq(subsfm_sb_solve(r.R, r.T, r.Z, NULL, s.x, NF, NP, NULL, &o, ws.ptr, bytes - 1),
                     SUBSFM_ERR_WORKSPACE_TOO_SMALL);
    tu_free(&ws);
    ws = tu_alloc(bytes, 8);
    ck_assert_int_eq(subsfm_sb_solve(r.R, r.T, r.Z, NULL, s.x, NF, NP, NULL, &o, ws.ptr, bytes),
                     SUBSFM_ERR_WORKSPACE_MISALIGNED);
    tu_free(&ws);
    for (mi = 0; mi < 4; ++mi) {
        /* too few points for a planar method; the largest m; m = 1 */
        o.method = planar_methods[mi];
        {
            /* the first 8 points of the scene */
            double x8[NF * 8 * 2];
            int i, p, k;
            for (i = 0; i < NF; ++i)
                for (p = 0; p < 8; ++p)
                    for (k = 0; k < 2; ++k) x8[(i * 8 + p) * 2 + k] = s.x[(i * NP + p) * 2 + k];
            solve(&r, x8, NF, SF_PLANAR_MIN_POINTS - 1, &o);
            ck_assert_int_eq(r.status, SUBSFM_ERR_BAD_SIZE);
        }
        o.multiple_b_count = 16;
        solve(&r, s.x, NF, NP, &o);
        ck_assert_int_ge(r.status, 0);
        o.multiple_b_count = 1;
        solve(&r, s.x, NF, NP, &o);
        ck_assert_int_ge(r.status, 0);
        o.multiple_b_count = 3;
    }
    /* options the planar methods read */
    o.method = SUBSFM_SB_METHOD_MULTIPLE_B;
    o.multiple_b_count = 17;
    ck_assert_int_eq(solve_status_default_size(s.x, &o), SUBSFM_ERR_BAD_OPTION);
    o.multiple_b_count = 0;
    ck_assert_int_eq(solve_status_default_size(s.x, &o), SUBSFM_ERR_BAD_OPTION);
    o.multiple_b_count = 3;
    o.multiple_b_alpha_deg = 90.0;
    ck_assert_int_eq(solve_status_default_size(s.x, &o), SUBSFM_ERR_BAD_OPTION);
    o.multiple_b_alpha_deg = 37.0;
    o.use_known_normal = 1; /* known_normal still zero */
    ck_assert_int_eq(solve_status_default_size(s.x, &o), SUBSFM_ERR_BAD_OPTION);
    o.known_normal[1] = NAN;
    ck_assert_int_eq(solve_status_default_size(s.x, &o), SUBSFM_ERR_BAD_OPTION);
    /* a planar method with a contradicting motion */
    subsfm_sb_options_init(&o);
    o.method = SUBSFM_SB_METHOD_HYBRID;
    o.motion = SUBSFM_MOTION_GENERAL;
    ck_assert_int_eq(solve_status_default_size(s.x, &o), SUBSFM_ERR_BAD_OPTION);
    /* a workspace sized for the defaults (m = 3) is too small for 16 b's (the
     * system (10) has 10 m low-rank columns) */
    o.motion = SUBSFM_MOTION_AUTO;
    o.method = SUBSFM_SB_METHOD_MULTIPLE_B;
    o.multiple_b_count = 16;
    ck_assert_int_eq(solve_status_default_size(s.x, &o), SUBSFM_ERR_WORKSPACE_TOO_SMALL);
}
END_TEST

START_TEST(planar_solve_allocates_nothing_and_is_deterministic)
{
    subsfm_sb_options o;
    scene s;
    double x_copy[NF * NP * 2], R[NF * 9], T[NF * 3], Z[NP], R2[NF * 9], T2[NF * 3], Z2[NP];
    size_t bytes = 0, i;
    tu_buffer big;
    unsigned char *ws;
    int st, mi;
    make_scene(&s, SUBSFM_MOTION_PLANAR, 0.1, 0.2, 1.0, 1200);
    memcpy(x_copy, s.x, sizeof x_copy);
    for (mi = 0; mi < 4; ++mi) {
        subsfm_sb_options_init(&o);
        o.method = planar_methods[mi];
        ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, NF, NP, &o), SUBSFM_OK);
        big = tu_alloc(bytes + 128, 0);
        memset(big.ptr, 0xA5, bytes + 128);
        ws = (unsigned char *)big.ptr + 64;
        st = subsfm_sb_solve(R, T, Z, NULL, s.x, NF, NP, NULL, &o, ws, bytes); /* warm-up */
        ck_assert_int_ge(st, 0);
#ifndef SUBSFM_ASAN
        ac_reset();
        st = subsfm_sb_solve(R2, T2, Z2, NULL, s.x, NF, NP, NULL, &o, ws, bytes);
        {
            long n_alloc = ac_count();
            ck_assert_int_eq(n_alloc, 0);
        }
#else
        st = subsfm_sb_solve(R2, T2, Z2, NULL, s.x, NF, NP, NULL, &o, ws, bytes);
#endif
        ck_assert_int_ge(st, 0);
        /* same input and options: the same bits */
        ck_assert(memcmp(R, R2, sizeof R) == 0 && memcmp(T, T2, sizeof T) == 0 && memcmp(Z, Z2, sizeof Z) == 0);
        for (i = 0; i < 64; ++i) {
            ck_assert_uint_eq(((unsigned char *)big.ptr)[i], 0xA5);
            ck_assert_uint_eq(ws[bytes + i], 0xA5);
        }
        ck_assert(tu_max_abs_diff(x_copy, s.x, NF * NP * 2) == 0.0);
        tu_free(&big);
    }
}
END_TEST

START_TEST(seed_changes_the_b_but_not_the_noise_free_answer)
{
    subsfm_sb_options o;
    scene s;
    solved r1, r2;
    double e[4];
    make_scene(&s, SUBSFM_MOTION_PLANAR, 0.2, 0.3, 0.0, 1300);
    subsfm_sb_options_init(&o);
    o.method = SUBSFM_SB_METHOD_MULTIPLE_B;
    o.refit_steps = 0;
    o.seed = 1;
    solve(&r1, s.x, NF, NP, &o);
    o.seed = 2;
    solve(&r2, s.x, NF, NP, &o);
    ck_assert_int_eq(r1.status, SUBSFM_OK);
    ck_assert_int_eq(r2.status, SUBSFM_OK);
    ck_assert(max_error(e, &s, &r1) < 1e-6);
    ck_assert(max_error(e, &s, &r2) < 1e-6);
    ck_assert(memcmp(r1.Z, r2.Z, sizeof r1.Z) != 0); /* different b's, different rounding */
}
END_TEST

/* The errors (degrees) of a forced planar solve of the Table 1 scene
 * (tau 0.1-0.2) with this noise and seed; the solve must succeed. */
static void forced_planar_errors(double e[4], int method, double noise_px, uint64_t seed)
{
    subsfm_sb_options o;
    scene s;
    solved r;
    make_scene(&s, SUBSFM_MOTION_PLANAR, 0.1, 0.2, noise_px, seed);
    subsfm_sb_options_init(&o);
    o.method = method;
    solve(&r, s.x, NF, NP, &o);
    ck_assert_int_eq(r.status, SUBSFM_OK);
    max_error(e, &s, &r);
}

START_TEST(refit_through_zero_depth_keeps_iterating)
{
    /* bench_planar.py's scene 686 of tau 0.1-0.2 at 2 px: at the third
     * iteration the refit's step pushed an inverse depth through zero; keeping
     * the previous iterate outright left it unchanged, the driver stopped as
     * converged 42.6 degrees off in translation and 61.1 in the normal. With
     * the step shortened inside the positive depths the solve goes on to the
     * answer the data support (the optimal algorithm from the truth: 20.5 and
     * 14.4 degrees; the solve: 19.9 and 14.7). */
    double e[4];
    forced_planar_errors(e, SUBSFM_SB_METHOD_HYBRID, 2.0, 100000 + 686);
    ck_assert_msg(e[1] < 25.0 && e[3] < 20.0, "errors %g %g %g %g", e[0], e[1], e[2], e[3]);
}
END_TEST

START_TEST(single_b_picks_the_axis_by_residual)
{
    /* A Table 1 scene (1 px) whose plane of motion nearly contains X
     * (n = (-0.987, 0.038, -0.158)): the paper's smallest v1^2 + v2^2 picked
     * the wrong axis every iteration and ended 72.5 degrees off in the
     * normal (at 20 points 21 of 1000 such scenes, 5 more failed; at 100
     * points 8 of 300, all with a normal nearly perpendicular to an axis).
     * Ranked by the image residual (as multiple b's start), 1.8 degrees. */
    double e[4];
    forced_planar_errors(e, SUBSFM_SB_METHOD_SINGLE_B, 1.0, 164);
    ck_assert_msg(e[3] < 5.0 && e[1] < 10.0, "errors %g %g %g %g", e[0], e[1], e[2], e[3]);
}
END_TEST

static Suite *planar_suite(void)
{
    Suite *s = suite_create("smallbase-planar");
    TCase *tc = tcase_create("steps");
    tcase_add_test(tc, steps_recover_exact_planar_data);
    tcase_add_test(tc, intersection_handles_zero_normal_components);
    suite_add_tcase(s, tc);
    tc = tcase_create("solver");
    tcase_set_timeout(tc, 120);
    tcase_add_test(tc, planar_methods_noise_free_are_exact);
    tcase_add_test(tc, paper_iteration_without_refit_is_exact);
    tcase_add_test(tc, known_normal_fixes_the_plane);
    tcase_add_test(tc, auto_uses_hybrid_for_planar_motion);
    tcase_add_test(tc, planar_methods_on_general_motion);
    tcase_add_test(tc, degenerate_planar_inputs_never_give_nan);
    tcase_add_test(tc, planar_sizes_options_and_workspace);
    tcase_add_test(tc, planar_solve_allocates_nothing_and_is_deterministic);
    tcase_add_test(tc, seed_changes_the_b_but_not_the_noise_free_answer);
    tcase_add_test(tc, refit_through_zero_depth_keeps_iterating);
    tcase_add_test(tc, single_b_picks_the_axis_by_residual);
    suite_add_tcase(s, tc);
    return s;
}

int main(void) { return tu_run_suite(planar_suite()); }
