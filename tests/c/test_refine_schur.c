/* test_refine_schur.c - Check suite for the linear algebra of the refinement
 * engine (issue 12: the Schur complement over observation lists). The
 * engine's outputs on six problems (calibrated general, planar, masked and
 * robust; projective plain and robust) must equal, to 1e-9, those of the
 * dense-W engine they replaced (commit be25600; projective: the cost and the
 * re-projections, check_projective()), kept in
 * test_refine_reference.h; the calibrated cases with the chord steps of
 * issue 12 off (sf_refine_solve_calibrated: those change the path, not the
 * linear algebra; the projective problem takes none). Running this binary with SUBSFM_PRINT_REFERENCE=1
 * prints the current outputs in that header's format instead of checking
 * them (how the header was made, on be25600). */
#include "testutil.h"
#include "test_refine_scenes.h"
#include "test_refine_reference.h"
#include "refine/refine.h"

#define N_CALIB (NF * 9 + NF * 3 + NP)
#define N_PROJ (PM * 12 + 4 * PN)

/* Outputs as one vector: final cost, iterations, then the solver's arrays. */
static int calibrated_case(double *out, int which)
{
    scene s;
    double R[NF * 9], T[NF * 3], X[NP * 3], Ro[NF * 9], To[NF * 3], Zo[NP];
    unsigned char vis[NF * NP];
    subsfm_refine_options o;
    subsfm_refine_report rep;
    size_t sz = 0;
    tu_buffer ws;
    int st, k;
    draw_scene(&s, 100 + (uint64_t)which, which == 1, 0.2, 1.0);
    perturb(R, T, X, &s, 200 + (uint64_t)which, 2.0, 0.1);
    subsfm_refine_options_init(&o);
    o.focal_px = FOCAL;
    o.planar = which == 1;
    o.uncertainty_tolerance = 0.0; /* the exact minimum, as the dense engine's */
    memset(vis, 1, sizeof vis);
    if (which == 2) /* every third entry of frames 1.. unobserved, each frame and point kept */
        for (k = NP; k < NF * NP; ++k) vis[k] = (k % 3) != 0;
    if (which == 3) {
        o.loss = SUBSFM_LOSS_CAUCHY;
        o.loss_scale_px = 2.0;
        for (k = 0; k < NF; ++k) s.x[2 * (k * NP + 3)] += 30.0 / FOCAL; /* one bad track */
    }
    ck_assert_int_eq(subsfm_refine_workspace_size(&sz, NF, NP, &o), SUBSFM_OK);
    ws = tu_alloc(sz, 0);
    subsfm_refine_report_init(&rep);
    /* chord steps off: the same path as the dense engine (only the linear algebra differs) */
    st = sf_refine_solve_calibrated(Ro, To, Zo, NULL, NULL, &rep, NULL, s.x, vis, R, T, NULL, X,
                                    o.planar ? s.n : NULL, NF, NP, &o, ws.ptr, sz, 0);
    tu_free(&ws);
    out[0] = rep.final_cost;
    out[1] = rep.iterations;
    memcpy(out + 2, Ro, sizeof Ro);
    memcpy(out + 2 + NF * 9, To, sizeof To);
    memcpy(out + 2 + NF * 12, Zo, sizeof Zo);
    return st;
}

static int projective_case(double *out, int which)
{
    pscene s;
    double P[PM * 12], X[4 * PN];
    subsfm_refine_options o;
    proj_out r;
    int st;
    draw_projective(&s, 300 + (uint64_t)which, 1.0);
    perturb_projective(P, X, &s, 400 + (uint64_t)which, 2e-3);
    subsfm_refine_options_init(&o);
    if (which == 1) {
        o.loss = SUBSFM_LOSS_HUBER;
        o.loss_scale_px = 1.5;
    }
    st = solve_projective(&r, s.u, P, X, &o);
    out[0] = r.rep.final_cost;
    out[1] = r.rep.iterations;
    memcpy(out + 2, r.P, sizeof r.P);
    memcpy(out + 2 + PM * 12, r.X, sizeof r.X);
    return st;
}

static void print_vector(const char *name, const double *v, int n)
{
    int k;
    printf("static const double %s[%d] = {\n", name, n);
    for (k = 0; k < n; ++k) printf("    %.17g,\n", v[k]);
    printf("};\n");
}

static void check_vector(const double *got, const double *want, int n)
{
    int k;
    ck_assert_double_eq_tol(got[0], want[0], 1e-9 * want[0]);
    ck_assert(got[1] == want[1]); /* the same iterations */
    for (k = 2; k < n; ++k) ck_assert_double_eq_tol(got[k], want[k], 1e-9 * fmax(1.0, fabs(want[k])));
}

/* Projective: the minimum is flat along directions of P and X (run to the
 * minimum, the two engines' P differ by 3e-7 relative for a cost equal to
 * 4e-16), so the outputs compared are what the cost determines: the cost and
 * the re-projections pi(P_i X_j), to 1e-9 of the image's extent. */
static void check_projective(const double *got, const double *want)
{
    double worst = 0.0, extent = 0.0;
    int i, j, a, b;
    ck_assert_double_eq_tol(got[0], want[0], 1e-9 * want[0]);
    for (i = 0; i < PM; ++i)
        for (j = 0; j < PN; ++j) {
            double yg[3], yw[3];
            for (a = 0; a < 3; ++a) {
                yg[a] = yw[a] = 0.0;
                for (b = 0; b < 4; ++b) {
                    yg[a] += got[2 + 12 * i + 4 * a + b] * got[2 + PM * 12 + b * PN + j];
                    yw[a] += want[2 + 12 * i + 4 * a + b] * want[2 + PM * 12 + b * PN + j];
                }
            }
            for (a = 0; a < 2; ++a) {
                worst = fmax(worst, fabs(yg[a] / yg[2] - yw[a] / yw[2]));
                extent = fmax(extent, fabs(yw[a] / yw[2]));
            }
        }
    ck_assert_double_lt(worst, 1e-9 * extent);
}

static int printing(void)
{
    (void)tu_max_abs_diff; /* testutil.h's, unused here */
    const char *e = getenv("SUBSFM_PRINT_REFERENCE");
    return e != NULL && e[0] == '1';
}

START_TEST(engine_outputs_match_the_dense_engine)
{
    static const double *calib_ref[4] = { ref_calib_0, ref_calib_1, ref_calib_2, ref_calib_3 };
    static const double *proj_ref[2] = { ref_proj_0, ref_proj_1 };
    double c[2 + N_CALIB], p[2 + N_PROJ];
    char name[32];
    int k;
    for (k = 0; k < 4; ++k) {
        ck_assert_int_eq(calibrated_case(c, k), SUBSFM_OK);
        if (printing()) {
            sprintf(name, "ref_calib_%d", k);
            print_vector(name, c, 2 + N_CALIB);
        } else {
            check_vector(c, calib_ref[k], 2 + N_CALIB);
        }
    }
    for (k = 0; k < 2; ++k) {
        ck_assert_int_eq(projective_case(p, k), SUBSFM_OK);
        if (printing()) {
            sprintf(name, "ref_proj_%d", k);
            print_vector(name, p, 2 + N_PROJ);
        } else {
            check_projective(p, proj_ref[k]);
        }
    }
}
END_TEST

static Suite *refine_schur_suite(void)
{
    Suite *s = suite_create("refine_schur");
    TCase *tc = tcase_create("schur");
    tcase_set_timeout(tc, 120);
    tcase_add_test(tc, engine_outputs_match_the_dense_engine);
    suite_add_tcase(s, tc);
    return s;
}

int main(void) { return tu_run_suite(refine_schur_suite()); }
