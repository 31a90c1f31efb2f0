/* test_refine_schur.c - Check suite for the linear algebra of the refinement
 * engine (issue 12: the Schur complement over observation lists). The
 * engine's outputs on six problems (calibrated general, planar, masked and
 * robust; projective plain and robust) must equal, to 1e-9, those of the
 * dense-W engine they replaced (commit be25600), kept in
 * test_refine_reference.h. Running this binary with SUBSFM_PRINT_REFERENCE=1
 * prints the current outputs in that header's format instead of checking
 * them (how the header was made, on be25600). */
#include "testutil.h"
#include "test_refine_scenes.h"
#include "test_refine_reference.h"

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
    st = subsfm_refine_solve_visible(Ro, To, Zo, NULL, NULL, &rep, NULL, s.x, vis, R, T, NULL, X,
                                     o.planar ? s.n : NULL, NF, NP, &o, ws.ptr, sz);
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
            check_vector(p, proj_ref[k], 2 + N_PROJ);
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
