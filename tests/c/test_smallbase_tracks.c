/* test_smallbase_tracks.c - subsfm_sb_solve_visible and the robust modes of
 * subsfm_sb_solve (issue 13): noise-free recovery with outlier tracks and with
 * tracks that leave the view, the inlier mask, determinism, every status; the
 * default call (robust = AUTO): outliers found, clean windows' bits unchanged. */
#include "testutil.h"
#include "sb_scene_util.h"
#ifndef SUBSFM_ASAN
#include "alloc_count.h"
#endif

#define FOCAL 250.0

/* Track p jumps by (dx, dy) pixels from frame j on. */
static void jump(scene *s, int p, int j, double dx, double dy)
{
    int i;
    for (i = j; i < NF; ++i) {
        s->x[(i * NP + p) * 2] += dx / FOCAL;
        s->x[(i * NP + p) * 2 + 1] += dy / FOCAL;
    }
}

typedef struct tracked {
    double R[NF * 9], T[NF * 3], Z[NP];
    unsigned char inl[NP];
    subsfm_sb_report rep;
    int status;
} tracked;

static void solve_tracks(tracked *r, const scene *s, const unsigned char *vis, int robust, uint64_t seed)
{
    subsfm_sb_options o;
    size_t bytes = 0;
    tu_buffer b;
    subsfm_sb_options_init(&o);
    o.robust = robust;
    o.seed = seed;
    ck_assert_int_eq(subsfm_sb_visible_workspace_size(&bytes, NF, NP, &o), SUBSFM_OK);
    b = tu_alloc(bytes, 0);
    subsfm_sb_report_init(&r->rep);
    r->status = subsfm_sb_solve_visible(r->R, r->T, r->Z, r->inl, &r->rep, s->x, vis, NF, NP, NULL, &o,
                                        b.ptr, bytes);
    tu_free(&b);
}

/* Largest rotation-entry, translation and depth differences to the truth,
 * the truth scaled to mean(Z) = 1 over the tracks in `keep` (NULL: all). */
static double truth_gap(const tracked *r, const scene *s, const unsigned char *keep)
{
    double mean = 0.0, gap;
    int p, i, n = 0;
    for (p = 0; p < NP; ++p)
        if (keep == NULL || keep[p]) { mean += s->Z[p]; ++n; }
    mean /= n;
    gap = tu_max_abs_diff(r->R, s->R, 9 * NF);
    for (i = 3; i < 3 * NF; ++i) {
        double d = fabs(r->T[i] - s->T[i] / mean);
        if (!(d <= gap)) gap = d;
    }
    for (p = 0; p < NP; ++p) {
        double d;
        if (keep != NULL && !keep[p]) continue;
        d = fabs(r->Z[p] - s->Z[p] / mean);
        if (!(d <= gap)) gap = d;
    }
    return gap;
}

START_TEST(robust_noise_free_clean_is_exact)
{
    scene s;
    tracked r;
    int p;
    make_scene(&s, SUBSFM_MOTION_GENERAL, 0.1, 0.2, 0.0, 11);
    solve_tracks(&r, &s, NULL, 1, 0);
    ck_assert_int_eq(r.status, SUBSFM_OK);
    ck_assert_int_eq(r.rep.inliers, NP);
    ck_assert_int_ge(r.rep.hypotheses, 3);
    for (p = 0; p < NP; ++p) ck_assert_int_eq(r.inl[p], 1);
    ck_assert_msg(truth_gap(&r, &s, NULL) < 1e-9, "gap %g", truth_gap(&r, &s, NULL));
    ck_assert(r.rep.residual < 1e-10);
}
END_TEST

START_TEST(robust_finds_the_outlier_tracks_noise_free)
{
    static const int bad[4] = {2, 7, 13, 19};
    scene s;
    tracked r;
    unsigned char keep[NP];
    int p, k;
    make_scene(&s, SUBSFM_MOTION_GENERAL, 0.1, 0.2, 0.0, 12);
    memset(keep, 1, sizeof keep);
    for (k = 0; k < 4; ++k) {
        jump(&s, bad[k], 1 + 2 * k, 6.0 + 10 * k, -5.0);
        keep[bad[k]] = 0;
    }
    solve_tracks(&r, &s, NULL, 1, 3);
    ck_assert_int_eq(r.status, SUBSFM_OK);
    for (p = 0; p < NP; ++p) ck_assert_msg(r.inl[p] == keep[p], "track %d", p);
    ck_assert_int_eq(r.rep.inliers, NP - 4);
    ck_assert_msg(truth_gap(&r, &s, keep) < 1e-8, "gap %g", truth_gap(&r, &s, keep));
    {   /* the plain solve is pulled away by the same tracks */
        tracked plain;
        solve_tracks(&plain, &s, NULL, 0, 3);
        ck_assert(plain.status >= 0);
        ck_assert(truth_gap(&plain, &s, keep) > 1e-4);
    }
}
END_TEST

START_TEST(robust_is_deterministic_and_the_solve_option_matches)
{
    scene s;
    tracked a, b;
    subsfm_sb_options o;
    subsfm_sb_report rep;
    double R[NF * 9], T[NF * 3], Z[NP];
    size_t bytes = 0, bytes2 = 0;
    tu_buffer w;
    make_scene(&s, SUBSFM_MOTION_GENERAL, 0.1, 0.2, 1.0, 13);
    jump(&s, 4, 2, 20.0, 15.0);
    jump(&s, 9, 1, -8.0, 30.0);
    solve_tracks(&a, &s, NULL, 1, 5);
    solve_tracks(&b, &s, NULL, 1, 5);
    ck_assert_int_eq(a.status, SUBSFM_OK);
    ck_assert(memcmp(a.R, b.R, sizeof a.R) == 0 && memcmp(a.T, b.T, sizeof a.T) == 0 &&
              memcmp(a.Z, b.Z, sizeof a.Z) == 0 && memcmp(a.inl, b.inl, sizeof a.inl) == 0);
    ck_assert(!a.inl[4] && !a.inl[9]);
    subsfm_sb_options_init(&o);
    o.robust = 1;
    o.seed = 5;
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, NF, NP, &o), SUBSFM_OK);
    ck_assert_int_eq(subsfm_sb_visible_workspace_size(&bytes2, NF, NP, &o), SUBSFM_OK);
    ck_assert_uint_eq(bytes, bytes2);
    w = tu_alloc(bytes, 0);
    subsfm_sb_report_init(&rep);
    ck_assert_int_eq(subsfm_sb_solve(R, T, Z, &rep, s.x, NF, NP, NULL, &o, w.ptr, bytes), SUBSFM_OK);
    ck_assert(memcmp(a.R, R, sizeof R) == 0 && memcmp(a.T, T, sizeof T) == 0 && memcmp(a.Z, Z, sizeof Z) == 0);
    ck_assert_int_eq(rep.inliers, a.rep.inliers);
    ck_assert_int_eq(subsfm_sb_solve(R, T, Z, &rep, s.x, NF, NP, NULL, &o, w.ptr, bytes - 1),
                     SUBSFM_ERR_WORKSPACE_TOO_SMALL);
    tu_free(&w);
}
END_TEST

/* Tracks 12..19 leave the view at frames 2..7 (frames 0 and 1 see them all). */
static void leaving_tracks(unsigned char vis[NF * NP], scene *s)
{
    int i, p;
    memset(vis, 1, NF * NP);
    for (p = 12; p < NP; ++p)
        for (i = 2 + (p - 12) % (NF - 2); i < NF; ++i) {
            vis[i * NP + p] = 0;
            s->x[(i * NP + p) * 2] = NAN; /* never read */
            s->x[(i * NP + p) * 2 + 1] = NAN;
        }
}

START_TEST(visible_noise_free_is_exact)
{
    scene s;
    tracked r;
    unsigned char vis[NF * NP];
    int p;
    make_scene(&s, SUBSFM_MOTION_GENERAL, 0.1, 0.2, 0.0, 14);
    leaving_tracks(vis, &s);
    solve_tracks(&r, &s, vis, 0, 0);
    ck_assert_int_eq(r.status, SUBSFM_OK);
    ck_assert_int_eq(r.rep.inliers, NP);
    for (p = 0; p < NP; ++p) ck_assert(r.inl[p] == 1);
    ck_assert_msg(truth_gap(&r, &s, NULL) < 1e-9, "gap %g", truth_gap(&r, &s, NULL));
    solve_tracks(&r, &s, vis, 1, 0); /* and robust with the mask */
    ck_assert_int_eq(r.status, SUBSFM_OK);
    ck_assert_int_eq(r.rep.inliers, NP);
    ck_assert_msg(truth_gap(&r, &s, NULL) < 1e-9, "gap %g", truth_gap(&r, &s, NULL));
}
END_TEST

START_TEST(visible_track_seen_only_in_frame_0_is_not_counted)
{
    scene s;
    tracked r;
    unsigned char vis[NF * NP], keep[NP];
    int i;
    make_scene(&s, SUBSFM_MOTION_GENERAL, 0.1, 0.2, 0.0, 15);
    memset(vis, 1, sizeof vis);
    memset(keep, 1, sizeof keep);
    for (i = 1; i < NF; ++i) vis[i * NP + 3] = 0;
    keep[3] = 0;
    solve_tracks(&r, &s, vis, 0, 0);
    ck_assert_int_eq(r.status, SUBSFM_OK);
    ck_assert_int_eq(r.inl[3], 0);
    ck_assert_int_eq(r.rep.inliers, NP - 1);
    ck_assert(r.Z[3] == 0.0);
    ck_assert_msg(truth_gap(&r, &s, keep) < 1e-9, "gap %g", truth_gap(&r, &s, keep));
}
END_TEST

/* Tracks that leave the view by their place in the image, as under forward
 * motion: the 8 tracks nearest the frame-0 centre stay; the other 12 leave
 * from frames 2..7 on (outermost first). */
static void peripheral_tracks_leave(unsigned char vis[NF * NP], const scene *s)
{
    double r2[NP];
    int p, q, rank;
    memset(vis, 1, NF * NP);
    for (p = 0; p < NP; ++p) r2[p] = s->x[2 * p] * s->x[2 * p] + s->x[2 * p + 1] * s->x[2 * p + 1];
    for (p = 0; p < NP; ++p) {
        int i;
        for (rank = 0, q = 0; q < NP; ++q) rank += r2[q] > r2[p] || (r2[q] == r2[p] && q < p);
        if (rank >= NP - 8) continue; /* among the 8 innermost */
        for (i = 2 + rank % (NF - 2); i < NF; ++i) vis[i * NP + p] = 0;
    }
}

/* With a mask the auto mode tests the two-stage answer (every counted track
 * refined), not the cameras of the complete tracks alone: central complete
 * tracks fix those cameras poorly, and the peripheral tracks' residuals at
 * them are not noise. On clean 1 px windows of that kind the answer is the
 * robust = OFF answer bit for bit (the test at the stage-1 cameras fired on
 * 5 of these 12 windows; on window 6 the robust stage's answer was returned
 * with 2 clean tracks rejected: translation error 13.5 against 7.9 degrees). */
START_TEST(visible_auto_tests_the_two_stage_answer)
{
    int k, p;
    for (k = 0; k < 12; ++k) {
        scene s;
        tracked a, b;
        unsigned char vis[NF * NP];
        make_scene(&s, SUBSFM_MOTION_GENERAL, 0.1, 0.2, 1.0, 600 + k);
        peripheral_tracks_leave(vis, &s);
        solve_tracks(&a, &s, vis, SUBSFM_SB_ROBUST_AUTO, 0);
        solve_tracks(&b, &s, vis, SUBSFM_SB_ROBUST_OFF, 0);
        ck_assert_int_eq(a.status, SUBSFM_OK);
        ck_assert_int_eq(a.status, b.status);
        ck_assert_msg(!(a.rep.stages & SUBSFM_SB_STAGE_OUTLIERS), "window %d: the robust stage ran", k);
        ck_assert(memcmp(a.R, b.R, sizeof a.R) == 0 && memcmp(a.T, b.T, sizeof a.T) == 0 &&
                  memcmp(a.Z, b.Z, sizeof a.Z) == 0);
        ck_assert_int_eq(a.rep.inliers, NP);
        for (p = 0; p < NP; ++p) ck_assert_int_eq(a.inl[p], 1);
    }
}
END_TEST

/* ... and finds gross outliers there: tracks that leave and 2 complete
 * tracks that jump, noise-free: the robust stage runs, the mask is exact and
 * the answer the truth. */
START_TEST(visible_auto_finds_the_outlier_tracks_noise_free)
{
    scene s;
    tracked r;
    unsigned char vis[NF * NP], keep[NP];
    int p;
    make_scene(&s, SUBSFM_MOTION_GENERAL, 0.1, 0.2, 0.0, 16);
    leaving_tracks(vis, &s);
    memset(keep, 1, sizeof keep);
    jump(&s, 2, 3, 12.0, -5.0);
    jump(&s, 7, 1, -6.0, 20.0);
    keep[2] = keep[7] = 0;
    solve_tracks(&r, &s, vis, SUBSFM_SB_ROBUST_AUTO, 0);
    ck_assert_int_eq(r.status, SUBSFM_OK);
    ck_assert(r.rep.stages & SUBSFM_SB_STAGE_OUTLIERS);
    ck_assert_int_eq(r.rep.inliers, NP - 2);
    for (p = 0; p < NP; ++p) ck_assert_msg(r.inl[p] == keep[p], "track %d", p);
    ck_assert_msg(truth_gap(&r, &s, keep) < 1e-8, "gap %g", truth_gap(&r, &s, keep));
}
END_TEST

START_TEST(statuses)
{
    scene s;
    subsfm_sb_options o;
    subsfm_sb_report rep;
    double R[NF * 9], T[NF * 3], Z[NP], R0[NF * 9];
    unsigned char vis[NF * NP], inl[NP];
    size_t bytes = 0;
    tu_buffer w;
    int p, i;
    make_scene(&s, SUBSFM_MOTION_GENERAL, 0.1, 0.2, 0.5, 16);
    subsfm_sb_options_init(&o);
    ck_assert_int_eq(o.robust, SUBSFM_SB_ROBUST_AUTO);
    ck_assert_int_eq(o.robust_hypotheses, 200);
    ck_assert_int_eq(subsfm_sb_visible_workspace_size(NULL, NF, NP, &o), SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_sb_visible_workspace_size(&bytes, NF, 7, &o), SUBSFM_ERR_BAD_SIZE);
    o.robust = 1;
    o.robust_hypotheses = 0;
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, NF, NP, &o), SUBSFM_ERR_BAD_OPTION);
    o.robust_hypotheses = 10001;
    ck_assert_int_eq(subsfm_sb_visible_workspace_size(&bytes, NF, NP, &o), SUBSFM_ERR_BAD_OPTION);
    o.robust_hypotheses = 200;
    ck_assert_int_eq(subsfm_sb_visible_workspace_size(&bytes, NF, NP, &o), SUBSFM_OK);
    w = tu_alloc(bytes, 0);
    subsfm_sb_report_init(&rep);
    ck_assert_int_eq(subsfm_sb_solve_visible(NULL, T, Z, inl, &rep, s.x, NULL, NF, NP, NULL, &o, w.ptr, bytes),
                     SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_sb_solve_visible(R, T, Z, inl, &rep, s.x, NULL, NF, NP, NULL, &o, NULL, bytes),
                     SUBSFM_ERR_NULL_POINTER);
    ck_assert_int_eq(subsfm_sb_solve_visible(R, T, Z, inl, &rep, s.x, NULL, NF, NP, NULL, &o, w.ptr, bytes - 1),
                     SUBSFM_ERR_WORKSPACE_TOO_SMALL);
    memset(vis, 1, sizeof vis);
    for (i = 0; i < NF * 9; ++i) R[i] = R0[i] = -7.0;
    vis[5] = 0; /* frame 0 must see every track */
    ck_assert_int_eq(subsfm_sb_solve_visible(R, T, Z, inl, &rep, s.x, vis, NF, NP, NULL, &o, w.ptr, bytes),
                     SUBSFM_ERR_BAD_OPTION);
    vis[5] = 1;
    vis[NP + 5] = 2;
    ck_assert_int_eq(subsfm_sb_solve_visible(R, T, Z, inl, &rep, s.x, vis, NF, NP, NULL, &o, w.ptr, bytes),
                     SUBSFM_ERR_BAD_OPTION);
    vis[NP + 5] = 1;
    s.x[(3 * NP + 6) * 2] = NAN; /* observed: refused */
    ck_assert_int_eq(subsfm_sb_solve_visible(R, T, Z, inl, &rep, s.x, vis, NF, NP, NULL, &o, w.ptr, bytes),
                     SUBSFM_ERR_NONFINITE);
    ck_assert(memcmp(R, R0, sizeof R) == 0); /* untouched on error */
    vis[3 * NP + 6] = 0; /* unobserved: never read */
    ck_assert_int_eq(subsfm_sb_solve_visible(R, T, Z, inl, &rep, s.x, vis, NF, NP, NULL, &o, w.ptr, bytes),
                     SUBSFM_OK);
    for (p = 0; p < 13; ++p) vis[(NF - 1) * NP + p] = 0; /* 7 complete tracks */
    ck_assert_int_eq(subsfm_sb_solve_visible(R, T, Z, inl, &rep, s.x, vis, NF, NP, NULL, &o, w.ptr, bytes),
                     SUBSFM_ERR_DEGENERATE);
    rep.struct_size = 3;
    ck_assert_int_eq(subsfm_sb_solve_visible(R, T, Z, inl, &rep, s.x, NULL, NF, NP, NULL, &o, w.ptr, bytes),
                     SUBSFM_ERR_BAD_STRUCT_SIZE);
    tu_free(&w);
}
END_TEST

START_TEST(workspace_bound_holds)
{
    static const int sizes[][2] = {{3, 8}, {4, 20}, {8, 20}, {8, 100}, {20, 9}, {6, 1000}};
    subsfm_sb_options o;
    int k, robust, motion;
    subsfm_sb_options_init(&o);
    for (k = 0; k < (int)(sizeof sizes / sizeof sizes[0]); ++k)
        for (robust = 0; robust <= 1; ++robust)
            for (motion = SUBSFM_MOTION_AUTO; motion <= SUBSFM_MOTION_LINEAR; ++motion) {
                size_t bytes = 0;
                const int nf = sizes[k][0], np = sizes[k][1];
                o.robust = robust;
                o.motion = motion;
                if (subsfm_sb_visible_workspace_size(&bytes, nf, np, &o) != SUBSFM_OK) continue;
                ck_assert_msg(bytes <= SUBSFM_SB_VISIBLE_WORKSPACE_MAX(nf, np), "%d x %d: %zu > %zu", nf,
                              np, bytes, (size_t)SUBSFM_SB_VISIBLE_WORKSPACE_MAX(nf, np));
            }
}
END_TEST

START_TEST(no_allocation_and_the_buffer_edges_untouched)
{
    scene s;
    subsfm_sb_options o;
    double R[NF * 9], T[NF * 3], Z[NP];
    unsigned char vis[NF * NP], inl[NP], *ws;
    size_t bytes = 0;
    tu_buffer big;
    subsfm_status st;
    int i;
    make_scene(&s, SUBSFM_MOTION_GENERAL, 0.1, 0.2, 1.0, 17);
    jump(&s, 6, 3, 25.0, -10.0);
    leaving_tracks(vis, &s);
    subsfm_sb_options_init(&o);
    o.robust = 1;
    ck_assert_int_eq(subsfm_sb_visible_workspace_size(&bytes, NF, NP, &o), SUBSFM_OK);
    big = tu_alloc(bytes + 128, 0);
    memset(big.ptr, 0xA5, bytes + 128);
    ws = (unsigned char *)big.ptr + 64;
    st = subsfm_sb_solve_visible(R, T, Z, inl, NULL, s.x, vis, NF, NP, NULL, &o, ws, bytes); /* warm-up */
    ck_assert_int_ge(st, 0);
#ifndef SUBSFM_ASAN
    ac_reset();
    st = subsfm_sb_solve_visible(R, T, Z, inl, NULL, s.x, vis, NF, NP, NULL, &o, ws, bytes);
    {
        long n_alloc = ac_count();
        ck_assert_int_eq(n_alloc, 0);
    }
#endif
    ck_assert_int_eq(st, SUBSFM_OK);
    ck_assert_int_eq(inl[6], 0);
    for (i = 0; i < 64; ++i) {
        ck_assert_uint_eq(((unsigned char *)big.ptr)[i], 0xA5);
        ck_assert_uint_eq(ws[bytes + i], 0xA5);
    }
    tu_free(&big);
}
END_TEST

/* ---- The default call (robust = SUBSFM_SB_ROBUST_AUTO) -------------------------------- */

typedef struct defaulted {
    double R[NF * 9], T[NF * 3], Z[NP];
    unsigned char inl[NP];
    subsfm_sb_report rep;
    int status;
} defaulted;

/* subsfm_sb_solve with the options as initialised, robust set to `robust`;
 * the mask from subsfm_sb_solve_visible (visible = NULL) with the same options,
 * whose R, T, Z must be the same bits. */
static void solve_default(defaulted *r, const double *x, int robust)
{
    subsfm_sb_options o;
    double R[NF * 9], T[NF * 3], Z[NP];
    size_t bytes = 0, vbytes = 0;
    tu_buffer b;
    subsfm_sb_options_init(&o);
    o.robust = robust;
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, NF, NP, &o), SUBSFM_OK);
    ck_assert_int_eq(subsfm_sb_visible_workspace_size(&vbytes, NF, NP, &o), SUBSFM_OK);
    if (vbytes < bytes) vbytes = bytes;
    b = tu_alloc(vbytes, 0);
    subsfm_sb_report_init(&r->rep);
    r->status = subsfm_sb_solve(r->R, r->T, r->Z, &r->rep, x, NF, NP, NULL, &o, b.ptr, bytes);
    if (robust == SUBSFM_SB_ROBUST_AUTO && r->status >= 0) {
        ck_assert_int_eq(subsfm_sb_solve_visible(R, T, Z, r->inl, NULL, x, NULL, NF, NP, NULL, &o, b.ptr, vbytes),
                         r->status);
        ck_assert(memcmp(R, r->R, sizeof R) == 0 && memcmp(T, r->T, sizeof T) == 0 &&
                  memcmp(Z, r->Z, sizeof Z) == 0);
    }
    tu_free(&b);
}

START_TEST(default_call_finds_the_outlier_tracks_noise_free)
{
    static const int bad[4] = {3, 8, 11, 17}; /* 20% of the tracks */
    scene s;
    defaulted r;
    unsigned char keep[NP];
    tracked t;
    int p, k;
    make_scene(&s, SUBSFM_MOTION_GENERAL, 0.1, 0.2, 0.0, 21);
    memset(keep, 1, sizeof keep);
    for (k = 0; k < 4; ++k) {
        jump(&s, bad[k], 2 + k, -7.0 - 9 * k, 4.0);
        keep[bad[k]] = 0;
    }
    solve_default(&r, s.x, SUBSFM_SB_ROBUST_AUTO);
    ck_assert_int_eq(r.status, SUBSFM_OK);
    ck_assert(r.rep.stages & SUBSFM_SB_STAGE_OUTLIERS);
    ck_assert_int_eq(r.rep.inliers, NP - 4);
    ck_assert_int_ge(r.rep.hypotheses, 3);
    for (p = 0; p < NP; ++p) ck_assert_msg(r.inl[p] == keep[p], "track %d", p);
    memcpy(t.R, r.R, sizeof t.R);
    memcpy(t.T, r.T, sizeof t.T);
    memcpy(t.Z, r.Z, sizeof t.Z);
    ck_assert_msg(truth_gap(&t, &s, keep) < 1e-8, "gap %g", truth_gap(&t, &s, keep));
}
END_TEST

/* Mean rotation and translation errors (degrees) of a default answer. */
static void motion_errors(double e[2], const defaulted *r, const scene *s)
{
    ck_assert_int_eq(subsfm_rotation_error_mean(&e[0], s->R, r->R, NF), SUBSFM_OK);
    ck_assert_int_eq(subsfm_translation_error(&e[1], s->T, r->T, NF), SUBSFM_OK);
}

/* The issue-13 criterion at 1 px through the default call: 4 of 20 tracks
 * (20%) jump 5-50 px from a frame on; over 20 scenes the mean errors within
 * 1.2x the clean scenes' default answers, >= 95% of the outliers marked at
 * <= 1% false alarms. */
START_TEST(default_call_with_20_percent_outliers_at_1px)
{
    double clean[2] = {0.0, 0.0}, dirty[2] = {0.0, 0.0};
    uint64_t g = 99;
    int k, found = 0, false_alarms = 0, q;
    for (k = 0; k < 20; ++k) {
        scene s;
        defaulted a, b;
        double e[2];
        int bad[4];
        make_scene(&s, SUBSFM_MOTION_GENERAL, 0.1, 0.2, 1.0, 400 + k);
        solve_default(&a, s.x, SUBSFM_SB_ROBUST_AUTO);
        ck_assert_int_eq(a.status, SUBSFM_OK);
        motion_errors(e, &a, &s);
        clean[0] += e[0];
        clean[1] += e[1];
        for (q = 0; q < 4; ++q) {
            double ang, mag;
            g = g * 6364136223846793005ull + 1442695040888963407ull;
            ang = 6.283185307179586 * (double)(g >> 11) / 9007199254740992.0;
            g = g * 6364136223846793005ull + 1442695040888963407ull;
            mag = 5.0 + 45.0 * (double)(g >> 11) / 9007199254740992.0;
            bad[q] = (5 * q + k) % NP;
            jump(&s, bad[q], 1 + (k + 2 * q) % (NF - 1), mag * cos(ang), mag * sin(ang));
        }
        solve_default(&b, s.x, SUBSFM_SB_ROBUST_AUTO);
        ck_assert_int_eq(b.status, SUBSFM_OK);
        motion_errors(e, &b, &s);
        dirty[0] += e[0];
        dirty[1] += e[1];
        for (q = 0; q < NP; ++q) {
            int outlier = q == bad[0] || q == bad[1] || q == bad[2] || q == bad[3];
            found += outlier && !b.inl[q];
            false_alarms += !outlier && !b.inl[q];
        }
    }
    ck_assert_msg(dirty[0] <= 1.2 * clean[0] && dirty[1] <= 1.2 * clean[1], "R %g vs %g, T %g vs %g",
                  dirty[0] / 20, clean[0] / 20, dirty[1] / 20, clean[1] / 20);
    ck_assert_msg(found >= 76, "found %d of 80", found);          /* 95% */
    ck_assert_msg(false_alarms <= 3, "false alarms %d of 320", false_alarms); /* 1% */
}
END_TEST

/* Clean windows: the test does not fire and the default answer is the same
 * bits as with the test off (robust = OFF), report included. */
START_TEST(clean_default_is_the_answer_without_the_test)
{
    int k;
    for (k = 0; k < 6; ++k) {
        scene s;
        defaulted a, b;
        make_scene(&s, k % 3 == 2 ? SUBSFM_MOTION_PLANAR : SUBSFM_MOTION_GENERAL, 0.1, 0.2, k < 3 ? 1.0 : 0.0,
                   500 + k);
        solve_default(&a, s.x, SUBSFM_SB_ROBUST_AUTO);
        solve_default(&b, s.x, SUBSFM_SB_ROBUST_OFF);
        ck_assert_int_eq(a.status, SUBSFM_OK);
        ck_assert_int_eq(a.status, b.status);
        ck_assert(!(a.rep.stages & SUBSFM_SB_STAGE_OUTLIERS));
        ck_assert(memcmp(a.R, b.R, sizeof a.R) == 0 && memcmp(a.T, b.T, sizeof a.T) == 0 &&
                  memcmp(a.Z, b.Z, sizeof a.Z) == 0 && memcmp(&a.rep, &b.rep, sizeof a.rep) == 0);
        ck_assert_int_eq(a.rep.hypotheses, 0);
        {
            int p;
            for (p = 0; p < NP; ++p) ck_assert_int_eq(a.inl[p], 1);
        }
    }
}
END_TEST

/* A window whose frame 1 repeats frame 0 (the robot stood still) with one
 * gross entry in it (the fuzzer's input "HRD%D": 3 x 32, linear motion, tau
 * 0.55, 1.5 px): the robust stage's inliers once solved to an answer whose own
 * mask kept 1 of 32 tracks, returned OK with the residual of that one track.
 * An answer never rests on fewer than SUBSFM_SB_MIN_POINTS tracks: robust =
 * ALWAYS fails with NO_CONVERGENCE or keeps that many, AUTO keeps the plain
 * answer then (every track). */
START_TEST(robust_answer_rests_on_enough_tracks)
{
    enum { F = 3, P = 32 };
    subsfm_sb_scene_options so;
    double x[F * P * 2], Rt[9 * F], Tt[3 * F], Zt[P], R[9 * F], T[3 * F], Z[P];
    int mode;
    subsfm_sb_scene_options_init(&so);
    so.nf = F;
    so.np = P;
    so.motion = SUBSFM_MOTION_LINEAR;
    so.tau_min = so.tau_max = 0.55;
    so.noise_px = 1.5;
    so.seed = 48;
    ck_assert_int_eq(subsfm_sb_scene_generate(x, Rt, Tt, Zt, NULL, NULL, &so), SUBSFM_OK);
    memcpy(x + 2 * P, x, sizeof(double) * 2 * P);
    x[2 * P + 2 * 26] *= 1.0 + (21.0 - 128.0) / 16.0;
    for (mode = SUBSFM_SB_ROBUST_ALWAYS; mode <= SUBSFM_SB_ROBUST_AUTO; ++mode) {
        subsfm_sb_options o;
        subsfm_sb_report rep;
        size_t bytes = 0;
        void *ws;
        subsfm_status st;
        subsfm_sb_options_init(&o);
        o.robust = mode;
        subsfm_sb_report_init(&rep);
        ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, F, P, &o), SUBSFM_OK);
        ws = malloc(bytes);
        ck_assert_ptr_nonnull(ws);
        st = subsfm_sb_solve(R, T, Z, &rep, x, F, P, NULL, &o, ws, bytes);
        free(ws);
        ck_assert_msg(st < 0 || rep.inliers >= SUBSFM_SB_MIN_POINTS, "robust %d: status %d on %d inliers", mode, st,
                      rep.inliers);
        if (mode == SUBSFM_SB_ROBUST_AUTO) ck_assert_int_ge(st, 0);
    }
}
END_TEST

/* The choice by consequence (sb_robust_keep.c): one track 10 px off in the
 * last frame of a 1 px window has a whitened misfit of about (100 (1 - 1/8)
 * + 14) sigma^2, far beyond the test's Bonferroni bound (about 44 sigma^2 for
 * 14 degrees of freedom and 20 tracks): the robust stage runs and sets it
 * aside, but one track of 20 off in one frame moves the cameras by less than
 * the inliers' noise, so the all-track answer comes back, the same bits as
 * with robust = OFF, with the track marked as a suspect. At 50 px the same
 * track moves them beyond it and the robust answer is returned. */
START_TEST(default_call_keeps_the_answer_a_suspect_track_does_not_move)
{
    int k, p;
    for (k = 0; k < 4; ++k) {
        scene s;
        defaulted a, b;
        int ones = 0;
        make_scene(&s, SUBSFM_MOTION_GENERAL, 0.1, 0.2, 1.0, 600 + k);
        jump(&s, 5, NF - 1, 10.0, 0.0);
        solve_default(&a, s.x, SUBSFM_SB_ROBUST_AUTO);
        solve_default(&b, s.x, SUBSFM_SB_ROBUST_OFF);
        ck_assert_int_eq(a.status, SUBSFM_OK);
        ck_assert_int_eq(a.status, b.status);
        ck_assert_msg(a.rep.stages & SUBSFM_SB_STAGE_SUSPECTS, "scene %d: stages %d", k, a.rep.stages);
        ck_assert(!(a.rep.stages & SUBSFM_SB_STAGE_OUTLIERS));
        ck_assert(memcmp(a.R, b.R, sizeof a.R) == 0 && memcmp(a.T, b.T, sizeof a.T) == 0 &&
                  memcmp(a.Z, b.Z, sizeof a.Z) == 0);
        ck_assert(a.rep.residual == b.rep.residual && a.rep.cost_after == b.rep.cost_after);
        ck_assert_int_eq(a.rep.stages & ~SUBSFM_SB_STAGE_SUSPECTS, b.rep.stages);
        ck_assert_int_eq(a.inl[5], 0);
        for (p = 0; p < NP; ++p) ones += a.inl[p];
        ck_assert_int_eq(a.rep.inliers, ones);
        ck_assert_int_ge(a.rep.hypotheses, 3);
        jump(&s, 5, NF - 1, 40.0, 0.0);
        solve_default(&a, s.x, SUBSFM_SB_ROBUST_AUTO);
        ck_assert_int_eq(a.status, SUBSFM_OK);
        ck_assert_msg(a.rep.stages & SUBSFM_SB_STAGE_OUTLIERS, "scene %d: stages %d", k, a.rep.stages);
        ck_assert_int_eq(a.inl[5], 0);
    }
}
END_TEST

/* The same choice with a mask: tracks that leave and one complete track
 * 10 px off in the last frame: the two-stage answer, robust = OFF's bits,
 * whether the test fires on it or not (the frame that fewer tracks reach
 * absorbs more of the offset: it fired on 2 of these 4 windows), the track a
 * suspect where it fired; at 50 px the robust answer (also where stage 1
 * found rotation only: a gross track can hide the translation). */
START_TEST(visible_auto_keeps_the_answer_a_suspect_track_does_not_move)
{
    int k, p, suspects = 0, robust = 0;
    for (k = 0; k < 4; ++k) {
        scene s;
        tracked a, b;
        unsigned char vis[NF * NP];
        int ones = 0;
        make_scene(&s, SUBSFM_MOTION_GENERAL, 0.1, 0.2, 1.0, 600 + k);
        leaving_tracks(vis, &s);
        jump(&s, 5, NF - 1, 10.0, 0.0);
        solve_tracks(&a, &s, vis, SUBSFM_SB_ROBUST_AUTO, 0);
        solve_tracks(&b, &s, vis, SUBSFM_SB_ROBUST_OFF, 0);
        ck_assert_int_eq(a.status, SUBSFM_OK);
        ck_assert_int_eq(a.status, b.status);
        ck_assert(!(a.rep.stages & SUBSFM_SB_STAGE_OUTLIERS));
        ck_assert(memcmp(a.R, b.R, sizeof a.R) == 0 && memcmp(a.T, b.T, sizeof a.T) == 0 &&
                  memcmp(a.Z, b.Z, sizeof a.Z) == 0);
        ck_assert(a.rep.residual == b.rep.residual);
        for (p = 0; p < NP; ++p) ones += a.inl[p];
        ck_assert_int_eq(a.rep.inliers, ones);
        if (a.rep.stages & SUBSFM_SB_STAGE_SUSPECTS) {
            ++suspects;
            ck_assert_int_eq(a.inl[5], 0);
            ck_assert_int_ge(a.rep.hypotheses, 3);
        } else {
            ck_assert_int_eq(ones, NP);
        }
        jump(&s, 5, NF - 1, 40.0, 0.0);
        solve_tracks(&a, &s, vis, SUBSFM_SB_ROBUST_AUTO, 0);
        if (a.status < 0) continue; /* stage 1 on the complete tracks failed (window 2: DEGENERATE) */
        ++robust;
        ck_assert_msg(a.rep.stages & SUBSFM_SB_STAGE_OUTLIERS, "scene %d: stages %d", k, a.rep.stages);
        ck_assert_int_eq(a.inl[5], 0);
    }
    ck_assert_int_ge(suspects, 2);
    ck_assert_int_ge(robust, 3); /* window 1: stage 1 found rotation only, the robust stage the motion */
}
END_TEST

START_TEST(robust_option_values)
{
    static const int bad[4] = {-1, 3, 4, 1000}; /* 3, 4: internal modes */
    scene s;
    subsfm_sb_options o;
    double R[NF * 9], T[NF * 3], Z[NP];
    unsigned char inl[NP];
    size_t bytes = 0, plain = 0, vis = 0;
    tu_buffer w;
    int k;
    make_scene(&s, SUBSFM_MOTION_GENERAL, 0.1, 0.2, 0.0, 23);
    subsfm_sb_options_init(&o);
    ck_assert_int_eq(subsfm_sb_visible_workspace_size(&vis, NF, NP, &o), SUBSFM_OK);
    w = tu_alloc(vis, 0);
    for (k = 0; k < 4; ++k) {
        o.robust = bad[k];
        ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, NF, NP, &o), SUBSFM_ERR_BAD_OPTION);
        ck_assert_int_eq(subsfm_sb_visible_workspace_size(&bytes, NF, NP, &o), SUBSFM_ERR_BAD_OPTION);
        ck_assert_int_eq(subsfm_sb_solve(R, T, Z, NULL, s.x, NF, NP, NULL, &o, w.ptr, vis), SUBSFM_ERR_BAD_OPTION);
        ck_assert_int_eq(subsfm_sb_solve_visible(R, T, Z, inl, NULL, s.x, NULL, NF, NP, NULL, &o, w.ptr, vis),
                         SUBSFM_ERR_BAD_OPTION);
    }
    /* the auto mode needs the robust stage's workspace; off, the plain solve's */
    o.robust = SUBSFM_SB_ROBUST_OFF;
    ck_assert_int_eq(subsfm_sb_workspace_size(&plain, NF, NP, &o), SUBSFM_OK);
    o.robust = SUBSFM_SB_ROBUST_AUTO;
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, NF, NP, &o), SUBSFM_OK);
    ck_assert_uint_eq(bytes, vis);
    ck_assert_uint_gt(bytes, plain);
    {
        const size_t bound = SUBSFM_SB_WORKSPACE_MAX(NF, NP);
        ck_assert_uint_le(bytes, bound);
    }
    ck_assert_int_eq(subsfm_sb_solve(R, T, Z, NULL, s.x, NF, NP, NULL, &o, w.ptr, bytes - 1),
                     SUBSFM_ERR_WORKSPACE_TOO_SMALL);
    o.select = 0; /* the paper's path: no refined answer to test, AUTO is OFF */
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, NF, NP, &o), SUBSFM_OK);
    o.robust = SUBSFM_SB_ROBUST_OFF;
    ck_assert_int_eq(subsfm_sb_workspace_size(&plain, NF, NP, &o), SUBSFM_OK);
    ck_assert_uint_eq(bytes, plain);
    tu_free(&w);
}
END_TEST

/* R_init where no solve starts from it (a mask, robust = ALWAYS or OFF in
 * subsfm_sb_solve_visible) is refused, outputs untouched, rather than ignored;
 * auto mode without a mask starts its default solve from it. */
START_TEST(r_init_refused_where_not_used)
{
    static const int robust[3] = {SUBSFM_SB_ROBUST_OFF, SUBSFM_SB_ROBUST_ALWAYS, SUBSFM_SB_ROBUST_AUTO};
    scene s;
    subsfm_sb_options o;
    double R[NF * 9], R0[NF * 9], T[NF * 3], Z[NP];
    unsigned char inl[NP], all[NF * NP];
    size_t bytes = 0;
    tu_buffer w;
    int k;
    make_scene(&s, SUBSFM_MOTION_GENERAL, 0.1, 0.2, 0.0, 29);
    memset(all, 1, sizeof all);
    memset(R0, 0x5a, sizeof R0);
    subsfm_sb_options_init(&o);
    o.robust = SUBSFM_SB_ROBUST_ALWAYS;
    ck_assert_int_eq(subsfm_sb_visible_workspace_size(&bytes, NF, NP, &o), SUBSFM_OK);
    w = tu_alloc(bytes, 0);
    for (k = 0; k < 3; ++k) {
        o.robust = robust[k];
        memcpy(R, R0, sizeof R);
        ck_assert_int_eq(subsfm_sb_solve_visible(R, T, Z, inl, NULL, s.x, all, NF, NP, s.R, &o, w.ptr, bytes),
                         SUBSFM_ERR_BAD_OPTION);
        if (robust[k] != SUBSFM_SB_ROBUST_AUTO)
            ck_assert_int_eq(subsfm_sb_solve_visible(R, T, Z, inl, NULL, s.x, NULL, NF, NP, s.R, &o, w.ptr, bytes),
                             SUBSFM_ERR_BAD_OPTION);
        ck_assert(memcmp(R, R0, sizeof R) == 0);
    }
    o.robust = SUBSFM_SB_ROBUST_ALWAYS;
    ck_assert_int_eq(subsfm_sb_solve(R, T, Z, NULL, s.x, NF, NP, s.R, &o, w.ptr, bytes), SUBSFM_ERR_BAD_OPTION);
    o.robust = SUBSFM_SB_ROBUST_AUTO;
    ck_assert_int_eq(subsfm_sb_solve_visible(R, T, Z, inl, NULL, s.x, NULL, NF, NP, s.R, &o, w.ptr, bytes),
                     SUBSFM_OK);
    ck_assert_int_eq(subsfm_sb_solve(R, T, Z, NULL, s.x, NF, NP, s.R, &o, w.ptr, bytes), SUBSFM_OK);
    tu_free(&w);
}
END_TEST

int main(void)
{
    Suite *s = suite_create("smallbase_tracks");
    TCase *tc = tcase_create("tracks");
    tcase_set_timeout(tc, 120);
    tcase_add_test(tc, robust_noise_free_clean_is_exact);
    tcase_add_test(tc, robust_finds_the_outlier_tracks_noise_free);
    tcase_add_test(tc, robust_is_deterministic_and_the_solve_option_matches);
    tcase_add_test(tc, visible_noise_free_is_exact);
    tcase_add_test(tc, visible_track_seen_only_in_frame_0_is_not_counted);
    tcase_add_test(tc, visible_auto_tests_the_two_stage_answer);
    tcase_add_test(tc, visible_auto_finds_the_outlier_tracks_noise_free);
    tcase_add_test(tc, statuses);
    tcase_add_test(tc, workspace_bound_holds);
    tcase_add_test(tc, no_allocation_and_the_buffer_edges_untouched);
    tcase_add_test(tc, default_call_finds_the_outlier_tracks_noise_free);
    tcase_add_test(tc, default_call_with_20_percent_outliers_at_1px);
    tcase_add_test(tc, clean_default_is_the_answer_without_the_test);
    tcase_add_test(tc, default_call_keeps_the_answer_a_suspect_track_does_not_move);
    tcase_add_test(tc, visible_auto_keeps_the_answer_a_suspect_track_does_not_move);
    tcase_add_test(tc, robust_option_values);
    tcase_add_test(tc, robust_answer_rests_on_enough_tracks);
    tcase_add_test(tc, r_init_refused_where_not_used);
    suite_add_tcase(s, tc);
    return tu_run_suite(s);
}
