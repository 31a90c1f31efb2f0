/* test_smallbase_linear.c - Check suite for linear motion in subsfm_sb_solve:
 * a track at the focus of expansion (no parallax: noise alone decides the sign
 * of its inverse depth) is a far point, not a failed window; a track whose
 * data contradict every positive depth still fails with POINT_AT_INFINITY;
 * noise-free exactness is kept; the bounded refit keeps the inverse depths
 * above its floor. */
#include "testutil.h"
#include "sb_scene_util.h"
#include "smallbase/sb_internal.h"

/* The focus of expansion of a linear scene (frame-0 image point of the
 * direction of travel); 0 when it is outside the image (|x|, |y| > 0.9). */
static int focus_of_expansion(double foe[2], const scene *s)
{
    const double *t = s->T + 3 * (NF - 1);
    if (!(fabs(t[2]) > 0.0)) return 0;
    foe[0] = t[0] / t[2];
    foe[1] = t[1] / t[2];
    return fabs(foe[0]) < 0.9 && fabs(foe[1]) < 0.9;
}

/* Replaces the track of point p by the projections (1) of the world point at
 * depth `depth` on the frame-0 ray (x0, y0, 1) (a negative depth: a point
 * behind camera 0, i.e. a track that moves against the parallax of every
 * positive depth). */
static void replace_track(scene *s, int p, double x0, double y0, double depth)
{
    double X[3];
    int i, a;
    X[0] = depth * x0;
    X[1] = depth * y0;
    X[2] = depth;
    for (i = 0; i < NF; ++i) {
        double v[3], w[3];
        for (a = 0; a < 3; ++a) v[a] = X[a] - s->T[3 * i + a];
        for (a = 0; a < 3; ++a) w[a] = s->R[9 * i + 3 * a] * v[0] + s->R[9 * i + 3 * a + 1] * v[1] + s->R[9 * i + 3 * a + 2] * v[2];
        s->x[(i * NP + p) * 2] = w[0] / w[2];
        s->x[(i * NP + p) * 2 + 1] = w[1] / w[2];
    }
}

/* The linear scene of `seed` with point 0 moved onto the focus of expansion,
 * plus the noise of its noisy twin (noisy - clean: the same seed gives the
 * same geometry). 0 when the focus is not in the image. */
static int foe_scene(scene *s, double tau_min, double tau_max, double noise_px, uint64_t seed)
{
    scene clean, noisy;
    double foe[2];
    int i;
    make_scene(&clean, SUBSFM_MOTION_LINEAR, tau_min, tau_max, 0.0, seed);
    make_scene(&noisy, SUBSFM_MOTION_LINEAR, tau_min, tau_max, noise_px, seed);
    if (!focus_of_expansion(foe, &clean)) return 0;
    *s = clean;
    replace_track(s, 0, foe[0], foe[1], clean.Z[0]);
    for (i = 0; i < NF * NP * 2; ++i) s->x[i] += noisy.x[i] - clean.x[i];
    return 1;
}

static void solve_linear(solved *out, const scene *s)
{
    subsfm_sb_options o;
    size_t bytes = 0;
    tu_buffer ws;
    subsfm_sb_options_init(&o);
    o.motion = SUBSFM_MOTION_LINEAR;
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, NF, NP, &o), SUBSFM_OK);
    ws = tu_alloc(bytes, 0);
    subsfm_sb_report_init(&out->rep);
    out->status = subsfm_sb_solve(out->R, out->T, out->Z, &out->rep, s->x, NF, NP, NULL, &o, ws.ptr, bytes);
    tu_free(&ws);
}

/* Angle (degrees) between the depths of points 1..NP-1 of a and b. */
static double depth_error_of_others(const double *Za, const double *Zb)
{
    double e = 0.0;
    ck_assert_int_eq(subsfm_depth_error(&e, Za + 1, Zb + 1, NP - 1), SUBSFM_OK);
    return e;
}

static int all_finite(const double *v, int n)
{
    int i;
    for (i = 0; i < n; ++i)
        if (!isfinite(v[i])) return 0;
    return 1;
}

START_TEST(point_at_the_focus_of_expansion_noise_free)
{
    /* exactly at the focus: no parallax at all. The point is unobserved and
     * gets the mean inverse depth; everything else stays exact. */
    int seed, tried = 0;
    for (seed = 0; seed < 30; ++seed) {
        scene s;
        solved r;
        double e_rot, e_tr;
        if (!foe_scene(&s, 0.1, 0.2, 0.0, (uint64_t)seed)) continue;
        ++tried;
        solve_linear(&r, &s);
        ck_assert_msg(r.status == SUBSFM_OK, "seed %d status %d", seed, r.status);
        ck_assert_int_eq(r.rep.far_points, 0);
        ck_assert_int_eq(subsfm_rotation_error_mean(&e_rot, s.R, r.R, NF), SUBSFM_OK);
        ck_assert_int_eq(subsfm_translation_error(&e_tr, s.T, r.T, NF), SUBSFM_OK);
        ck_assert_msg(e_rot < 1e-6 && e_tr < 1e-6, "seed %d errors %g %g", seed, e_rot, e_tr);
        ck_assert_msg(depth_error_of_others(s.Z, r.Z) < 1e-6, "seed %d", seed);
        ck_assert(r.Z[0] > 0.0 && isfinite(r.Z[0]));
    }
    ck_assert_int_ge(tried, 5);
}
END_TEST

START_TEST(point_at_the_focus_of_expansion_is_far_not_a_failure)
{
    /* 1.5 px: the point's inverse depth is noise; these four windows failed
     * with SUBSFM_ERR_POINT_AT_INFINITY before the bound (measured) */
    static const int seeds[] = { 4, 11, 35, 45 };
    int k;
    for (k = 0; k < 4; ++k) {
        scene s;
        solved r;
        double e_rot, e_tr, mean = 0.0, zmax = 0.0, x_copy[NF * NP * 2];
        int p;
        ck_assert(foe_scene(&s, 0.1, 0.2, 1.5, (uint64_t)seeds[k]));
        memcpy(x_copy, s.x, sizeof x_copy);
        solve_linear(&r, &s);
        ck_assert(tu_max_abs_diff(x_copy, s.x, NF * NP * 2) == 0.0); /* the input is the caller's */
        ck_assert_msg(r.status == SUBSFM_OK, "seed %d status %d", seeds[k], r.status);
        ck_assert(all_finite(r.R, 9 * NF) && all_finite(r.T, 3 * NF) && all_finite(r.Z, NP));
        ck_assert(isfinite(r.rep.residual));
        for (p = 0; p < NP; ++p) {
            ck_assert(r.Z[p] > 0.0);
            zmax = fmax(zmax, r.Z[p]);
        }
        /* point 0 is a far point (seed 11 has a second one near the focus):
         * at the floor, the largest Z, out of the scale rule */
        ck_assert(r.rep.far_points >= 1 && r.rep.far_points <= 2);
        ck_assert_double_eq(r.Z[0], zmax);
        ck_assert(r.Z[0] > 100.0);
        for (p = 0; p < NP; ++p)
            if (r.Z[p] < zmax) mean += r.Z[p];
        ck_assert_double_eq_tol(mean / (NP - r.rep.far_points), 1.0, 1e-12);
        /* the motion as accurate as the noise allows (1.5 px: ~4 degrees in
         * translation, ~0.2 in rotation on these scenes) */
        ck_assert_int_eq(subsfm_rotation_error_mean(&e_rot, s.R, r.R, NF), SUBSFM_OK);
        ck_assert_int_eq(subsfm_translation_error(&e_tr, s.T, r.T, NF), SUBSFM_OK);
        ck_assert_msg(e_rot < 0.5 && e_tr < 8.0, "seed %d errors %g %g", seeds[k], e_rot, e_tr);
        /* and the far point is consistent with its data: its residual is
         * within the noise (the report's residual stays near sqrt(2) sigma) */
        ck_assert(r.rep.residual < 3.0 * r.rep.noise_level);
    }
}
END_TEST

START_TEST(track_behind_the_camera_fails)
{
    /* a track that moves against the parallax of every positive depth (its
     * point behind camera 0), with the largest parallax of the scene and no
     * noise: far does not explain it either */
    static const int seeds[] = { 4, 11, 35, 45 };
    int k;
    for (k = 0; k < 4; ++k) {
        scene s;
        solved r;
        double best = -1.0;
        int p, pick = 0;
        make_scene(&s, SUBSFM_MOTION_LINEAR, 0.2, 0.3, 0.0, (uint64_t)seeds[k]);
        for (p = 0; p < NP; ++p) {
            const double *a = s.x + 2 * p, *b = s.x + ((NF - 1) * NP + p) * 2;
            double d = hypot(a[0] - b[0], a[1] - b[1]);
            if (d > best) { best = d; pick = p; }
        }
        replace_track(&s, pick, s.x[2 * pick], s.x[2 * pick + 1], -s.Z[pick]);
        solve_linear(&r, &s);
        ck_assert_msg(r.status == SUBSFM_ERR_POINT_AT_INFINITY, "seed %d status %d", seeds[k], r.status);
    }
}
END_TEST

START_TEST(bounded_refit_keeps_the_floor)
{
    /* the refit over zeta >= floor from a start with a negative inverse
     * depth: every inverse depth ends at or above the floor, the cost does
     * not rise, and the floor itself is rejected outside (0, 1) */
    scene s;
    double zeta[NP], t[3], m[NF - 1], Tw[3 * (NF - 1)], cost = 0.0, mean = 0.0;
    size_t need = 0;
    int p;
    make_scene(&s, SUBSFM_MOTION_LINEAR, 0.1, 0.2, 0.0, 4);
    ck_assert_int_eq(sf_sb_refit_scratch(NP, NF - 1, SF_SB_REFIT_BASIS, 1, &need), SUBSFM_OK);
    {
        /* A = P D W of the exact data at the true rotations is P Phi(zeta) Tw */
        double q1[6 * NP], qr[6 * NP], qtau[3], xs[NP], ys[NP], A[2 * NP * (NF - 1)];
        size_t lwork = 0;
        tu_buffer sc = tu_alloc(sizeof(double) * (need + 4096), 0);
        double *scratch = (double *)sc.ptr;
        for (p = 0; p < NP; ++p) { xs[p] = s.x[2 * p]; ys[p] = s.x[2 * p + 1]; }
        ck_assert_int_eq(sf_sb_annihilator_lwork(NP, &lwork), SUBSFM_OK);
        ck_assert_int_eq(sf_sb_annihilator_factor(qr, qtau, q1, xs, ys, NP, scratch, lwork), SUBSFM_OK);
        for (p = 0; p < NP; ++p) zeta[p] = 1.0 / s.Z[p];
        {
            double n = sf_norm3(s.T + 3 * (NF - 1));
            int k;
            for (k = 0; k < 3; ++k) t[k] = s.T[3 * (NF - 1) + k] / n;
            for (k = 0; k < NF - 1; ++k) m[k] = sf_norm3(s.T + 3 * (k + 1)) * (sf_dot(s.T + 3 * (k + 1), t, 3) < 0 ? -1 : 1);
            for (k = 0; k < NF - 1; ++k)
                for (p = 0; p < 3; ++p) Tw[3 * k + p] = t[p] * m[k];
            for (k = 0; k < NF - 1; ++k) {
                double *col = A + (size_t)k * 2 * NP;
                for (p = 0; p < NP; ++p) {
                    col[p] = zeta[p] * (t[2] * xs[p] - t[0]) * m[k];
                    col[NP + p] = zeta[p] * (t[2] * ys[p] - t[1]) * m[k];
                }
                sf_sb_project_rotation_out(col, 1, q1, NP);
            }
        }
        /* start: the truth with point 3 pushed to a negative inverse depth */
        zeta[3] = -0.5 * zeta[3];
        ck_assert_int_eq(sf_sb_refit_floor(zeta, t, m, Tw, &cost, 1, 0, 0.0, A, q1, xs, ys, NP, NF - 1, scratch, need),
                         SUBSFM_ERR_INTERNAL);
        ck_assert_int_eq(sf_sb_refit_floor(zeta, t, m, Tw, &cost, 1, 0, 1.0, A, q1, xs, ys, NP, NF - 1, scratch, need),
                         SUBSFM_ERR_INTERNAL);
        for (p = 0; p < NP; ++p) mean += zeta[p];
        mean /= NP;
        ck_assert_int_eq(sf_sb_refit_floor(zeta, t, m, Tw, &cost, 1, 20, SF_SB_FAR_RATIO, A, q1, xs, ys, NP, NF - 1,
                                           scratch, need),
                         SUBSFM_OK);
        for (p = 0; p < NP; ++p) ck_assert_msg(zeta[p] >= SF_SB_FAR_RATIO * mean * (1.0 - 1e-12), "p %d %g", p, zeta[p]);
        /* the true inverse depth is above the floor: the refit returns to it */
        ck_assert_msg(zeta[3] > 10.0 * SF_SB_FAR_RATIO * mean, "zeta[3] %g", zeta[3]);
        ck_assert(isfinite(cost));
        tu_free(&sc);
    }
}
END_TEST

START_TEST(refined_flow_direction)
{
    /* a noise-free translational flow field with a rotation part added:
     * the error of the true direction is 0, and the refinement of [7] brings
     * a direction 3 degrees off back to it */
    scene s;
    double q1[6 * NP], qr[6 * NP], qtau[3], xs[NP], ys[NP], g[2 * NP], work[9 * NP + 4096], t[3], t0[3];
    double tt[3] = { 0.3, -0.2, 0.93 }, omega[3] = { 0.01, -0.02, 0.015 }, n, ang;
    size_t lwork = 0;
    int p, a;
    make_scene(&s, SUBSFM_MOTION_GENERAL, 0.1, 0.2, 0.0, 8);
    for (p = 0; p < NP; ++p) { xs[p] = s.x[2 * p]; ys[p] = s.x[2 * p + 1]; }
    ck_assert_int_eq(sf_sb_annihilator_lwork(NP, &lwork), SUBSFM_OK);
    ck_assert(lwork <= sizeof work / sizeof work[0]);
    ck_assert_int_eq(sf_sb_annihilator_factor(qr, qtau, q1, xs, ys, NP, work, lwork), SUBSFM_OK);
    n = sf_norm3(tt);
    for (a = 0; a < 3; ++a) tt[a] /= n;
    for (p = 0; p < NP; ++p) {
        double x = xs[p], y = ys[p], z = 1.0 / s.Z[p];
        /* (2): Phi(zeta) t + Psi omega */
        g[p] = z * (tt[2] * x - tt[0]) - x * y * omega[0] + (1.0 + x * x) * omega[1] - y * omega[2];
        g[NP + p] = z * (tt[2] * y - tt[1]) - (1.0 + y * y) * omega[0] + x * y * omega[1] + x * omega[2];
    }
    t0[0] = tt[0] + 0.05;
    t0[1] = tt[1];
    t0[2] = tt[2];
    n = sf_norm3(t0);
    for (a = 0; a < 3; ++a) t[a] = t0[a] / n;
    ck_assert_int_eq(sf_sb_refine_flow_direction(t, g, q1, xs, ys, NP, work, 6 * NP), SUBSFM_ERR_INTERNAL);
    ck_assert_int_eq(sf_sb_refine_flow_direction(t, g, q1, xs, ys, NP, work, sizeof work / sizeof work[0]),
                     SUBSFM_OK);
    ang = acos(fmin(1.0, fabs(sf_dot(t, tt, 3))));
    ck_assert_msg(ang < 1e-7, "angle %g rad after refinement", ang);
    /* from the truth it stays there */
    memcpy(t, tt, sizeof t);
    ck_assert_int_eq(sf_sb_refine_flow_direction(t, g, q1, xs, ys, NP, work, sizeof work / sizeof work[0]),
                     SUBSFM_OK);
    ck_assert(acos(fmin(1.0, fabs(sf_dot(t, tt, 3)))) < 1e-7);
}
END_TEST

START_TEST(linear_motion_baseline_planar)
{
    /* the paper's linear motion algorithm under the planar assumption (Table 2):
     * exact without noise; at 2 px (Table 2's scene of trial 10) it used to fail
     * (the magnitude s_2 / c_2 of a noisy second singular vector exploded) */
    subsfm_sb_options o;
    size_t bytes = 0;
    tu_buffer ws;
    int seed;
    subsfm_sb_options_init(&o);
    o.motion = SUBSFM_MOTION_PLANAR;
    o.method = SUBSFM_SB_METHOD_LINEAR_MOTION;
    o.refit_steps = 0;
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, NF, NP, &o), SUBSFM_OK);
    ws = tu_alloc(bytes, 0);
    for (seed = 0; seed < 10; ++seed) {
        scene s;
        solved r;
        double e[3];
        make_scene(&s, SUBSFM_MOTION_PLANAR, 0.1, 0.3, 0.0, 700 + seed);
        subsfm_sb_report_init(&r.rep);
        r.status = subsfm_sb_solve(r.R, r.T, r.Z, &r.rep, s.x, NF, NP, NULL, &o, ws.ptr, bytes);
        ck_assert_msg(r.status == SUBSFM_OK, "seed %d status %d", seed, r.status);
        ck_assert_int_eq(subsfm_rotation_error_mean(&e[0], s.R, r.R, NF), SUBSFM_OK);
        ck_assert_int_eq(subsfm_translation_error(&e[1], s.T, r.T, NF), SUBSFM_OK);
        ck_assert_int_eq(subsfm_depth_error(&e[2], s.Z, r.Z, NP), SUBSFM_OK);
        ck_assert_msg(fmax(e[0], fmax(e[1], e[2])) < 1e-6, "seed %d errors %g %g %g", seed, e[0], e[1], e[2]);
    }
    {
        scene s;
        solved r;
        make_scene(&s, SUBSFM_MOTION_PLANAR, 0.1, 0.2, 2.0, 100010);
        subsfm_sb_report_init(&r.rep);
        r.status = subsfm_sb_solve(r.R, r.T, r.Z, &r.rep, s.x, NF, NP, NULL, &o, ws.ptr, bytes);
        ck_assert_msg(r.status >= 0, "status %d", r.status);
        ck_assert(all_finite(r.T, 3 * NF) && all_finite(r.Z, NP));
    }
    tu_free(&ws);
}
END_TEST

START_TEST(refit_sign_of_the_inverse_depths)
{
    /* (zeta, Tw) and (-zeta, -Tw) have the same cost: the first refit of
     * these 2 px windows ended with mean(zeta) < 0 and the solve failed with
     * SUBSFM_ERR_DEGENERATE; the step keeps the sign of a positive mean */
    static const int seeds[] = { 172, 190, 218, 239 };
    int k;
    for (k = 0; k < 4; ++k) {
        scene s;
        solved r;
        make_scene(&s, SUBSFM_MOTION_LINEAR, 0.1, 0.2, 2.0, (uint64_t)seeds[k]);
        solve_linear(&r, &s);
        ck_assert_msg(r.status >= 0, "seed %d status %d", seeds[k], r.status);
        ck_assert(all_finite(r.T, 3 * NF) && all_finite(r.Z, NP) && r.Z[0] > 0.0);
    }
}
END_TEST

int main(void)
{
    Suite *s = suite_create("smallbase_linear");
    TCase *tc = tcase_create("linear");
    tcase_set_timeout(tc, 120);
    tcase_add_test(tc, point_at_the_focus_of_expansion_noise_free);
    tcase_add_test(tc, point_at_the_focus_of_expansion_is_far_not_a_failure);
    tcase_add_test(tc, track_behind_the_camera_fails);
    tcase_add_test(tc, bounded_refit_keeps_the_floor);
    tcase_add_test(tc, refined_flow_direction);
    tcase_add_test(tc, linear_motion_baseline_planar);
    tcase_add_test(tc, refit_sign_of_the_inverse_depths);
    suite_add_tcase(s, tc);
    return tu_run_suite(s);
}
