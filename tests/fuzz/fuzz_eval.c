/* fuzz_eval.c - the harness over the error measures, the outlier rule, the
 * projective evaluation (Euclidean fit, invariant) and both scene
 * generators' option space (fuzz_entry_points.c says what is asserted; here
 * also: an error measure lies in its documented range, the outlier count is
 * the number of flags, the fit of an exact projective image of the points is
 * exact, the invariant is invariant, a generator gives the same bits twice). */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "fuzz_common.h"

/* An error measure's result: in [0, hi] on success, untouched on error. */
static void check_angle(int st, const double *err, double hi, const char *who)
{
    check_status_known(st);
    if (st < 0 ? !untouched(err, sizeof *err) : !(*err >= 0.0 && *err <= hi)) fail(who, st);
}

static void fuzz_error_measures(reader *r)
{
    subsfm_sb_scene_options so;
    double *x, *R, *T, *Z, *x2, *R2, *T2, *Z2, *err = sentinel_buffer(sizeof(double)), n1[3], n2[3];
    const int nf = 2 + take_byte(r) % 6, np = 1 + take_byte(r) % 20, which = take_byte(r) % 6;
    int k, st, count;
    subsfm_sb_scene_options_init(&so);
    so.nf = nf;
    so.np = np;
    so.seed = take_byte(r);
    x2 = R2 = T2 = Z2 = NULL;
    if (generate_sb_scene(&so, &x, &R, &T, &Z) != SUBSFM_OK) goto done_scene;
    so.seed += 1000;
    if (generate_sb_scene(&so, &x2, &R2, &T2, &Z2) != SUBSFM_OK) goto done;
    for (k = 0; k < 3; ++k) { n1[k] = T[3 + k]; n2[k] = T2[3 + k]; }
    corrupt(r, R2, (size_t)nf * 9, 9);
    corrupt(r, T2, (size_t)nf * 3, 3);
    corrupt(r, Z2, (size_t)np, 0);
    corrupt(r, n2, 3, 0);
    count = (int)take_byte(r) % 12 - 2; /* sizes at and beyond the valid range */
    if (count > nf) count = nf;
    /* every measure on each input (they are cheap); `which` picks the one
     * whose size argument is drawn off its range */
    fuzz_count(FE_ROTATION_ERROR);
    check_angle(st = subsfm_rotation_error(err, R + 9, R2 + 9), err, 180.0, "rotation_error out of range");
    memset(err, SENTINEL, sizeof *err);
    fuzz_count(FE_ROTATION_ERROR_MEAN);
    check_angle(st = subsfm_rotation_error_mean(err, R, R2, which == 1 ? count : nf), err, 180.0,
                "rotation_error_mean out of range");
    memset(err, SENTINEL, sizeof *err);
    fuzz_count(FE_VECTOR_ANGLE_ERROR);
    check_angle(st = subsfm_vector_angle_error(err, Z, Z2, which == 2 ? (size_t)(take_byte(r) % (np + 1)) : (size_t)np),
                err, 180.0, "vector_angle_error out of range");
    memset(err, SENTINEL, sizeof *err);
    fuzz_count(FE_TRANSLATION_ERROR);
    check_angle(st = subsfm_translation_error(err, T, T2, which == 3 ? count : nf), err, 180.0,
                "translation_error out of range");
    memset(err, SENTINEL, sizeof *err);
    fuzz_count(FE_DEPTH_ERROR);
    check_angle(st = subsfm_depth_error(err, Z, Z2, which == 4 ? (count < np ? count : np) : np), err, 180.0,
                "depth_error out of range"); /* count is clamped to nf, Z has np entries */
    memset(err, SENTINEL, sizeof *err);
    fuzz_count(FE_NORMAL_ERROR);
    check_angle(st = subsfm_normal_error(err, n1, n2), err, 90.0, "normal_error out of range");
    /* the same argument twice: no error (rotations from the generator) */
    fuzz_count(FE_ROTATION_ERROR);
    if (subsfm_rotation_error(err, R + 9, R + 9) != SUBSFM_OK || !(*err <= 1e-6))
        fail("rotation_error of a rotation with itself is not 0", SUBSFM_OK);
done:
    free(x2); free(R2); free(T2); free(Z2);
done_scene:
    free(x); free(R); free(T); free(Z);
    free(err);
}

static void fuzz_outliers(reader *r)
{
    const int ntrials = 1 + take_byte(r) % 80, nparams = take_byte(r) % (SUBSFM_OUTLIERS_MAX_PARAMS + 3) - 1;
    const size_t ne = (size_t)ntrials * (nparams > 0 ? nparams : 1);
    double *e = malloc(ne * sizeof(double)), k_sigma = 0.5 * (take_byte(r) % 20);
    int *flag = sentinel_buffer((size_t)ntrials * sizeof(int)), n_out = -7, st, t, sum = 0;
    size_t k;
    for (k = 0; k < ne; ++k) e[k] = (double)((k * 2654435761u + take_byte(r)) % 1000) / 100.0;
    corrupt(r, e, ne, nparams > 0 ? (size_t)nparams : 1);
    if (take_byte(r) % 8 == 0) k_sigma = special_value(take_byte(r));
    fuzz_count(FE_OUTLIERS);
    st = subsfm_outliers(flag, &n_out, e, ntrials, nparams, k_sigma);
    check_status_known(st);
    if (st < 0) {
        if (!untouched(flag, (size_t)ntrials * sizeof(int)) || n_out != -7) fail("outliers wrote outputs on error", st);
    } else {
        for (t = 0; t < ntrials; ++t) {
            int bad = 0, p;
            if (flag[t] != 0 && flag[t] != 1) fail("outliers: a flag that is not 0 or 1", st);
            for (p = 0; p < nparams; ++p) bad |= !isfinite(e[(size_t)t * nparams + p]);
            if (bad && !flag[t]) fail("outliers: a non-finite trial not flagged", st);
            sum += flag[t];
        }
        if (sum != n_out) fail("outliers: n_outliers is not the number of flags", st);
    }
    free(e); free(flag);
}

/* Y = A X for the 4 x 4 A (row-major) and X[4][n]. */
static void transform(double *Y, const double *A, const double *X, int n)
{
    int r, c, j;
    for (r = 0; r < 4; ++r)
        for (j = 0; j < n; ++j) {
            double s = 0.0;
            for (c = 0; c < 4; ++c) s += A[4 * r + c] * X[(size_t)c * n + j];
            Y[(size_t)r * n + j] = s;
        }
}

static void fuzz_projective_evaluation(reader *r)
{
    subsfm_proj_scene_options so;
    const int n = 1 + take_byte(r) % 30, corrupted = take_byte(r) % 2;
    double *u = malloc((size_t)2 * 2 * n * sizeof(double)), *XE = malloc((size_t)4 * n * sizeof(double));
    double *Xh = malloc((size_t)4 * n * sizeof(double)), *Xfit = sentinel_buffer((size_t)3 * n * sizeof(double));
    double A[16], M[16], rms = -1.0, inv1 = 0.0, inv2 = 0.0;
    int k, st, st2;
    subsfm_proj_scene_options_init(&so);
    so.m = 2;
    so.n = n;
    so.seed = take_byte(r);
    fuzz_count(FE_PROJ_SCENE_GENERATE);
    if (subsfm_proj_scene_generate(u, NULL, XE, &so) != SUBSFM_OK) goto done;
    for (k = 0; k < 16; ++k) A[k] = (k % 5 == 0 ? 1.0 : 0.0) + ((int)take_byte(r) - 128) / 512.0;
    A[15] = 1.0 + fabs(A[15]) * 1e-3; /* keep the mapped points off the plane at infinity */
    A[12] = A[13] = A[14] = 1e-5;
    transform(Xh, A, XE, n);
    if (corrupted) {
        corrupt(r, Xh, (size_t)4 * n, 0);
        corrupt(r, XE, (size_t)4 * n, 0);
    }
    fuzz_count(FE_PROJ_EUCLIDEAN_FIT);
    st = subsfm_proj_euclidean_fit(&rms, M, Xfit, Xh, XE, n);
    check_status_known(st);
    if (st < 0 && (!untouched(Xfit, (size_t)3 * n * sizeof(double)) || rms != -1.0))
        fail("proj_euclidean_fit wrote outputs on error", st);
    if (st >= 0 && !(rms >= 0.0 && isfinite(rms) && finite_all(Xfit, (size_t)3 * n)))
        fail("proj_euclidean_fit: non-finite or negative rms", st);
    if (st >= 0 && !corrupted && !(rms <= 1e-6 * so.box_side))
        fail("proj_euclidean_fit: an exact projective image does not fit exactly", st);
    fuzz_count(FE_PROJ_INVARIANT);
    st = subsfm_proj_invariant(&inv1, XE, n);
    check_status_known(st);
    fuzz_count(FE_PROJ_INVARIANT);
    st2 = subsfm_proj_invariant(&inv2, Xh, n);
    check_status_known(st2);
    if (st >= 0 && st2 >= 0 && !corrupted && !(fabs(inv1 - inv2) <= 1e-6 * (1.0 + fabs(inv1))))
        fail("proj_invariant is not invariant to a projective map", st);
done:
    free(u); free(XE); free(Xh); free(Xfit);
}

/* One option of a generator set from the input: a special value, a scaling
 * or an integer field off its range. */
static void fuzz_generators(reader *r)
{
    const int which = take_byte(r) % 2, field = take_byte(r) % 14;
    const double v = special_value(take_byte(r)), f = 1.0 + ((int)take_byte(r) - 128) / 32.0;
    if (which == 0) {
        subsfm_sb_scene_options o;
        double *x, *R, *T, *Z, *x2, *R2, *T2, *Z2, nrm[3];
        int st, st2;
        subsfm_sb_scene_options_init(&o);
        o.np = 1 + take_byte(r) % 30;
        o.nf = 2 + take_byte(r) % 8;
        switch (field) {
        case 0: o.np = (int)take_byte(r) - 2; break;
        case 1: o.nf = (int)take_byte(r) % 12 - 2; break;
        case 2: o.motion = (int)take_byte(r) % 7 - 1; break;
        case 3: o.fov_deg = field & 1 ? v : o.fov_deg * f; break;
        case 4: o.depth_min = v; break;
        case 5: o.depth_max *= f; break;
        case 6: o.tau_min = v; break;
        case 7: o.tau_max = o.tau_max * f; break;
        case 8: o.max_rotation_deg = o.max_rotation_deg * f * 4; break;
        case 9: o.image_size_px = v; break;
        case 10: o.noise_px = v; break;
        case 11: o.struct_size = take_byte(r); break;
        case 12: o.max_rotation_deg = v; break;
        default: o.seed = (uint64_t)take_byte(r) << 56; break;
        }
        if (o.np < 1 || o.nf < 2) { /* sizes the checks must refuse before any write */
            double one[2];
            fuzz_count(FE_SB_SCENE_GENERATE);
            if (subsfm_sb_scene_generate(one, one, one, one, NULL, NULL, &o) >= 0)
                fail("sb_scene_generate accepted a bad size", SUBSFM_OK);
            return;
        }
        if (o.np > 60) o.np = 60;
        if (o.nf > 12) o.nf = 12;
        x = sentinel_buffer((size_t)o.nf * o.np * 2 * sizeof(double));
        R = sentinel_buffer((size_t)o.nf * 9 * sizeof(double));
        T = sentinel_buffer((size_t)o.nf * 3 * sizeof(double));
        Z = sentinel_buffer((size_t)o.np * sizeof(double));
        x2 = malloc((size_t)o.nf * o.np * 2 * sizeof(double));
        R2 = malloc((size_t)o.nf * 9 * sizeof(double));
        T2 = malloc((size_t)o.nf * 3 * sizeof(double));
        Z2 = malloc((size_t)o.np * sizeof(double));
        fuzz_count(FE_SB_SCENE_GENERATE);
        st = subsfm_sb_scene_generate(x, R, T, Z, nrm, NULL, &o);
        check_status_known(st);
        if (st < 0 && !(untouched(x, (size_t)o.nf * o.np * 2 * sizeof(double)) && untouched(Z, (size_t)o.np * sizeof(double))))
            fail("sb_scene_generate wrote outputs on error", st);
        if (st >= 0) {
            if (!finite_all(x, (size_t)o.nf * o.np * 2) || !finite_all(R, (size_t)o.nf * 9) ||
                !finite_all(T, (size_t)o.nf * 3) || !finite_all(Z, (size_t)o.np))
                fail("sb_scene_generate: non-finite scene", st);
            fuzz_count(FE_SB_SCENE_GENERATE);
            st2 = subsfm_sb_scene_generate(x2, R2, T2, Z2, NULL, NULL, &o);
            if (st2 != st || memcmp(x, x2, (size_t)o.nf * o.np * 2 * sizeof(double)) != 0 ||
                memcmp(Z, Z2, (size_t)o.np * sizeof(double)) != 0)
                fail("sb_scene_generate: not the same bits twice", st2);
        }
        free(x); free(R); free(T); free(Z); free(x2); free(R2); free(T2); free(Z2);
    } else {
        subsfm_proj_scene_options o;
        double *u, *P, *X, *u2;
        int st, st2;
        subsfm_proj_scene_options_init(&o);
        o.n = 1 + take_byte(r) % 30;
        o.m = 1 + take_byte(r) % 8;
        switch (field) {
        case 0: o.n = (int)take_byte(r) - 2; break;
        case 1: o.m = (int)take_byte(r) % 12 - 2; break;
        case 2: o.slowly_varying = (int)take_byte(r) % 4 - 1; break;
        case 3: o.box_side = v; break;
        case 4: o.distance *= f; break;
        case 5: o.focal_mean = v; break;
        case 6: o.focal_std *= f * 8; break;
        case 7: o.skew_std = v; break;
        case 8: o.aspect_mean *= f; break;
        case 9: o.pp_std = v; break;
        case 10: o.step_deg = v; o.slowly_varying = 1; break;
        case 11: o.struct_size = take_byte(r); break;
        case 12: o.noise_px = v; break;
        default: o.aspect_std = v; break;
        }
        if (o.n < 1 || o.m < 1) { /* sizes the checks must refuse before any write */
            double one[2];
            fuzz_count(FE_PROJ_SCENE_GENERATE);
            if (subsfm_proj_scene_generate(one, NULL, NULL, &o) >= 0)
                fail("proj_scene_generate accepted a bad size", SUBSFM_OK);
            return;
        }
        if (o.n > 60) o.n = 60;
        if (o.m > 12) o.m = 12;
        u = sentinel_buffer((size_t)o.m * o.n * 2 * sizeof(double));
        P = sentinel_buffer((size_t)o.m * 12 * sizeof(double));
        X = sentinel_buffer((size_t)o.n * 4 * sizeof(double));
        u2 = malloc((size_t)o.m * o.n * 2 * sizeof(double));
        fuzz_count(FE_PROJ_SCENE_GENERATE);
        st = subsfm_proj_scene_generate(u, P, X, &o);
        check_status_known(st);
        if (st < 0 && !(untouched(u, (size_t)o.m * o.n * 2 * sizeof(double)) &&
                        untouched(P, (size_t)o.m * 12 * sizeof(double)) && untouched(X, (size_t)o.n * 4 * sizeof(double))))
            fail("proj_scene_generate wrote outputs on error", st);
        if (st >= 0) {
            if (!finite_all(u, (size_t)o.m * o.n * 2) || !finite_all(P, (size_t)o.m * 12) || !finite_all(X, (size_t)o.n * 4))
                fail("proj_scene_generate: non-finite scene", st);
            fuzz_count(FE_PROJ_SCENE_GENERATE);
            st2 = subsfm_proj_scene_generate(u2, NULL, NULL, &o);
            if (st2 != st || memcmp(u, u2, (size_t)o.m * o.n * 2 * sizeof(double)) != 0)
                fail("proj_scene_generate: not the same bits twice", st2);
        }
        free(u); free(P); free(X); free(u2);
    }
}

void fuzz_eval(reader *r)
{
    switch (take_byte(r) % 4) {
    case 0: fuzz_error_measures(r); break;
    case 1: fuzz_outliers(r); break;
    case 2: fuzz_projective_evaluation(r); break;
    default: fuzz_generators(r); break;
    }
}
