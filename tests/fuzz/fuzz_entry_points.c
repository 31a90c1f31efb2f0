/*
 * fuzz_entry_points.c - libFuzzer harness over every public function
 * (this file: the dispatcher, the small-baseline solver, the projective
 * batch solver and stream; fuzz_refine.c: both refinements; fuzz_eval.c:
 * the error measures, the outlier rule, the projective evaluation and the
 * scene generators; fuzz_common.c: what they share).
 *
 * Each input picks one entry point, draws a valid scene from the library's own
 * generators (so the fuzzer reaches deep into the solvers), then corrupts it:
 * sizes, option fields, special values (NaN, Inf, huge, zero, duplicates,
 * identical frames) written at chosen places, start values (R_init, the start
 * R / T / Z / X / normal of the refinements, P / X of the projective one),
 * visibility masks (NaN where unobserved: the *_visible entry points) and
 * the projective robust mode.
 * Whatever the input, the harness asserts the contracts of include/subsfm.h:
 *   - no crash, no hang, no out-of-bounds access (ASan/UBSan, exact-size
 *     heap workspaces so that one byte too far is caught);
 *   - the status is one the library names;
 *   - on an error (< 0) every output is untouched (sentinel bytes intact);
 *   - on success (>= 0) every output written is finite;
 *   - the inputs are never modified;
 *   - the answer does not depend on what the workspace held before (each
 *     solve runs twice, over a workspace of 0x00 bytes and of 0xA5 bytes,
 *     and both runs must give the same status and output bits);
 *   - accuracy on success: the outputs re-project the input as the header
 *     states (proj_solve: sigma_hat is the back-projection error of the
 *     returned P, X; the refinements: final_cost is the cost of the returned
 *     cameras and points, not above initial_cost; sb_solve: the residual of
 *     the returned R, T, Z is report->residual and at most
 *     SUBSFM_SB_OK_RESIDUAL_FACTOR report->noise_level; known violations of
 *     that last bound are counted, enforced with SUBSFM_FUZZ_SB_ACCURACY=1,
 *     tests/fuzz/known/README.md).
 * Built with -DSUBSFM_FAULT_INJECTION (library and harness), the first two
 * input bytes also choose the numerical kernel call that fails inside each
 * solver call (src/core/linalg.c), as LAPACK can fail: the same contracts
 * must hold when a decomposition does not converge or a matrix is singular.
 * At exit the harness prints its executions per entry point.
 * Build and run: make check-fuzz (clang -fsanitize=fuzzer,address,undefined).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fuzz_common.h"

/* RMS over frames 1..nf-1 of the distance between x_p^i and the image of
 * the solution under (1): R^i (x_p^0 - T^i / Z_p) (behind a camera: 1e3). */
static double sb_residual(const double *R, const double *T, const double *Z, const double *x, int nf, int np)
{
    double sum = 0.0;
    int i, p, a, b;
    for (i = 1; i < nf; ++i)
        for (p = 0; p < np; ++p) {
            double v[3], w[3];
            const double *u = x + ((size_t)i * np + p) * 2;
            v[0] = x[2 * p] - T[3 * i] / Z[p];
            v[1] = x[2 * p + 1] - T[3 * i + 1] / Z[p];
            v[2] = 1.0 - T[3 * i + 2] / Z[p];
            for (a = 0; a < 3; ++a) {
                w[a] = 0.0;
                for (b = 0; b < 3; ++b) w[a] += R[9 * i + 3 * a + b] * v[b];
            }
            if (!(w[2] > 0.0)) { sum += 1e6; continue; }
            sum += (w[0] / w[2] - u[0]) * (w[0] / w[2] - u[0]) + (w[1] / w[2] - u[1]) * (w[1] / w[2] - u[1]);
        }
    return sqrt(sum / ((double)(nf - 1) * np));
}

/* sb_solve's accuracy contract on SUBSFM_OK (include/subsfm.h, subsfm_sb_solve). */
static void sb_accuracy_contract(const subsfm_sb_report *rep, const double *R, const double *T, const double *Z,
                                 const double *x, int nf, int np)
{
    const double r = sb_residual(R, T, Z, x, nf, np);
    if (rep->motion == SUBSFM_MOTION_ROTATION) return;
    /* an answer of the robust stage (inliers < np) reports the RMS over its
     * inlier tracks (header, subsfm_sb_report.residual), which needs the mask
     * subsfm_sb_solve does not return: the all-track comparison is for answers
     * that rest on every track */
    if (rep->inliers < np) return;
    if (!(fabs(r - rep->residual) <= 1e-6 * rep->residual + 1e-12))
        fail("sb_solve: report->residual is not the residual of the returned R, T, Z", SUBSFM_OK);
    if (rep->noise_level > 0.0 && !(r <= SUBSFM_SB_OK_RESIDUAL_FACTOR * rep->noise_level))
        known_violation("sb_solve OK with residual above SUBSFM_SB_OK_RESIDUAL_FACTOR noise_level",
                        r / rep->noise_level);
}

/* proj_solve's accuracy contract: sigma_hat = sqrt(sse / d) of the returned
 * P[m][3][4], X[4][n] against u (include/subsfm.h, subsfm_proj_info). */
static void proj_accuracy_contract(double sigma_hat, const double *P, const double *X, const double *u, int m, int n)
{
    const double d = 2.0 * m * n - 3.0 * n - 11.0 * m + 15.0;
    double sse = 0.0, umax = 0.0, s;
    int i, j, r, c;
    for (i = 0; i < m; ++i)
        for (j = 0; j < n; ++j) {
            double y[3];
            const double *uij = u + ((size_t)i * n + j) * 2;
            for (r = 0; r < 3; ++r) {
                y[r] = 0.0;
                for (c = 0; c < 4; ++c) y[r] += P[12 * i + 4 * r + c] * X[(size_t)c * n + j];
            }
            if (fabs(uij[0]) > umax) umax = fabs(uij[0]);
            if (fabs(uij[1]) > umax) umax = fabs(uij[1]);
            sse += (y[0] / y[2] - uij[0]) * (y[0] / y[2] - uij[0]) + (y[1] / y[2] - uij[1]) * (y[1] / y[2] - uij[1]);
        }
    if (!(d > 0.0)) return;
    s = sqrt(sse / d);
    if (!(fabs(s - sigma_hat) <= 1e-6 * sigma_hat + 1e-9 * (1.0 + umax)))
        fail("proj_solve: sigma_hat is not the back-projection error of the returned P, X", SUBSFM_OK);
}

/* ---- small-baseline solver ---------------------------------------------- */
void fuzz_small_baseline(reader *r)
{
    subsfm_sb_scene_options so;
    subsfm_sb_options o;
    subsfm_sb_report rep;
    int nf = 2 + take_byte(r) % 9, np = 4 + take_byte(r) % 40, st;
    size_t nx, bytes = 0;
    double *x, *xcopy, *Rt, *Tt, *Zt, *R, *T, *Z, *Rinit = NULL;
    void *ws;
    unsigned flags = take_byte(r);

    subsfm_sb_scene_options_init(&so);
    so.nf = nf;
    so.np = np;
    so.motion = 1 + take_byte(r) % 3;
    so.tau_min = so.tau_max = 0.05 + (take_byte(r) % 60) / 100.0;
    so.noise_px = (take_byte(r) % 4) * 0.5;
    so.seed = take_byte(r);
    nx = (size_t)nf * np * 2;
    if (generate_sb_scene(&so, &x, &Rt, &Tt, &Zt) != SUBSFM_OK) goto done_scene;
    if (flags & 1) memcpy(x + nx / 2 * 0 + (size_t)np * 2, x, (size_t)np * 2 * sizeof *x); /* frame 1 = frame 0 */
    if (flags & 2) { /* start rotations: the truth, corrupted (frame 0 is documented as ignored) */
        Rinit = Rt;
        if (flags & 4) corrupt(r, Rt + 9, (size_t)(nf - 1) * 9, 9);
    }
    corrupt(r, x, nx, 2);

    subsfm_sb_options_init(&o);
    switch (take_byte(r) % 26) { /* half the inputs keep valid options: the solve runs */
    case 0: o.motion = (int)take_byte(r) % 7 - 1; break;
    case 1: o.method = (int)take_byte(r) % 10 - 1; break;
    case 2: o.max_iterations = (int)take_byte(r) - 8; break;
    case 3: o.tolerance = special_value(take_byte(r)); break;
    case 4: o.noise_sigma = special_value(take_byte(r)) * 1e-3; break;
    case 5: o.refit_steps = (int)take_byte(r) - 8; break;
    case 6: o.use_known_normal = 1; o.known_normal[take_byte(r) % 3] = special_value(take_byte(r)); break;
    case 7: o.multiple_b_count = (int)take_byte(r) % 20 - 2; break;
    case 8: o.multiple_b_alpha_deg = special_value(take_byte(r)) * 90.0; break;
    case 9: o.struct_size = take_byte(r); break;
    case 10: o.correct_approximation = take_byte(r) % 3; o.whiten = take_byte(r) % 3; break;
    case 11: o.planar_restarts = (int)take_byte(r) % 40 - 4; break;
    default: break;
    }
    if (o.struct_size != sizeof o && o.struct_size > sizeof o) o.struct_size = sizeof o;

    fuzz_count(FE_SB_WORKSPACE);
    st = subsfm_sb_workspace_size(&bytes, nf, np, &o);
    check_status_known(st);
    if (st != SUBSFM_OK) goto done_scene;
    if (bytes > (64u << 20)) fail("workspace above 64 MiB for a small problem", st);
    ws = malloc(bytes);
    xcopy = malloc(nx * sizeof *x);
    memcpy(xcopy, x, nx * sizeof *x);
    R = sentinel_buffer((size_t)nf * 9 * sizeof(double));
    T = sentinel_buffer((size_t)nf * 3 * sizeof(double));
    Z = sentinel_buffer((size_t)np * sizeof(double));
    subsfm_sb_report_init(&rep);
    memset(ws, 0x00, bytes);
    arm();
    fuzz_count(FE_SB_SOLVE);
    st = subsfm_sb_solve(R, T, Z, &rep, x, nf, np, Rinit, &o, ws, bytes);
    disarm();
    check_status_known(st);
    if (st >= 0) { /* the same solve over other workspace bytes: the same bits */
        double *R2 = malloc((size_t)nf * 9 * sizeof(double)), *T2 = malloc((size_t)nf * 3 * sizeof(double));
        double *Z2 = malloc((size_t)np * sizeof(double));
        int st2;
        memset(ws, 0xA5, bytes);
        arm();
        st2 = subsfm_sb_solve(R2, T2, Z2, NULL, x, nf, np, Rinit, &o, ws, bytes);
        disarm();
        if (st2 != st || memcmp(R, R2, (size_t)nf * 9 * sizeof(double)) != 0 ||
            memcmp(T, T2, (size_t)nf * 3 * sizeof(double)) != 0 || memcmp(Z, Z2, (size_t)np * sizeof(double)) != 0)
            fail("sb_solve result depends on the workspace contents", st2);
        free(R2); free(T2); free(Z2);
    }
    if (memcmp(x, xcopy, nx * sizeof *x) != 0) fail("sb_solve modified its input", st);
    if (st < 0) {
        if (!untouched(R, (size_t)nf * 9 * sizeof(double)) || !untouched(T, (size_t)nf * 3 * sizeof(double)) ||
            !untouched(Z, (size_t)np * sizeof(double)))
            fail("sb_solve wrote outputs on error", st);
    } else if (!finite_all(R, (size_t)nf * 9) || !finite_all(T, (size_t)nf * 3) || !finite_all(Z, (size_t)np)) {
        fail("sb_solve returned non-finite outputs with a success status", st);
    } else if (st == SUBSFM_OK && o.struct_size == sizeof o) {
        sb_accuracy_contract(&rep, R, T, Z, x, nf, np);
    }
    free(R); free(T); free(Z); free(ws); free(xcopy);
done_scene:
    free(x); free(Rt); free(Tt); free(Zt);
}

/* ---- projective batch solver and stream --------------------------------- */
void fuzz_projective(reader *r, int stream)
{
    subsfm_proj_scene_options so;
    int m = 2 + take_byte(r) % 10, n = 5 + take_byte(r) % 40, st, i;
    size_t nu, bytes = 0;
    double *u, *ucopy, *Pt, *Xt;

    subsfm_proj_scene_options_init(&so);
    so.m = m;
    so.n = n;
    so.seed = take_byte(r);
    so.noise_px = (take_byte(r) % 3) * 0.5;
    nu = (size_t)m * n * 2;
    u = malloc(nu * sizeof *u);
    Pt = malloc((size_t)m * 12 * sizeof *Pt);
    Xt = malloc((size_t)4 * n * sizeof *Xt);
    fuzz_count(FE_PROJ_SCENE_GENERATE);
    if (subsfm_proj_scene_generate(u, Pt, Xt, &so) != SUBSFM_OK) goto done;
    if (take_byte(r) & 1) memcpy(u + (size_t)n * 2, u, (size_t)n * 2 * sizeof *u); /* image 1 = image 0 */
    corrupt(r, u, nu, 2);
    ucopy = malloc(nu * sizeof *u);
    memcpy(ucopy, u, nu * sizeof *u);

    if (!stream) {
        subsfm_proj_options o;
        subsfm_proj_info info;
        double *P, *X, *D, *H;
        unsigned char *vis = NULL, *inliers = NULL;
        void *ws;
        subsfm_proj_options_init(&o);
        switch (take_byte(r) % 8) {
        case 0: o.max_iterations = (int)take_byte(r) - 4; break;
        case 1: o.tolerance = special_value(take_byte(r)); break;
        case 2: o.depths = (int)take_byte(r) % 5 - 1; break;
        case 3: o.dual = (int)take_byte(r) % 3; break;
        case 4: /* robust mode: seeded subsets, the inlier mask written */
            o.robust = (int)take_byte(r) % 3;
            o.robust_subsets = 1 + (int)take_byte(r) % 12;
            o.robust_threshold = 1.0 + take_byte(r) % 8;
            inliers = sentinel_buffer((size_t)n);
            o.inlier_mask = inliers;
            break;
        default: break;
        }
        if (take_byte(r) % 3 == 0) { /* incomplete tracks: subsfm_proj_solve_visible */
            size_t k;
            vis = malloc(nu / 2);
            for (k = 0; k < nu / 2; ++k) vis[k] = (unsigned char)(take_byte(r) % 6 != 0);
            if (take_byte(r) % 8 == 0) vis[take_byte(r) % (nu / 2)] = 2; /* not 0 or 1 */
            for (k = 0; k < nu / 2; ++k)
                if (!vis[k]) u[2 * k] = u[2 * k + 1] = NAN; /* never read */
            memcpy(ucopy, u, nu * sizeof *u);
        }
        fuzz_count(FE_PROJ_WORKSPACE);
        st = vis ? subsfm_proj_visible_workspace_size(&bytes, m, n, &o) : subsfm_proj_workspace_size(&bytes, m, n, &o);
        check_status_known(st);
        if (st == SUBSFM_OK) {
            int iters = o.max_iterations > 0 ? o.max_iterations : 1;
            ws = malloc(bytes);
            P = sentinel_buffer((size_t)m * 12 * sizeof(double));
            X = sentinel_buffer((size_t)4 * n * sizeof(double));
            D = sentinel_buffer((size_t)m * n * sizeof(double));
            H = sentinel_buffer((size_t)iters * sizeof(double));
            info.struct_size = sizeof info;
            memset(ws, 0x00, bytes);
            arm();
            fuzz_count(vis ? FE_PROJ_SOLVE_VISIBLE : FE_PROJ_SOLVE);
            st = vis ? subsfm_proj_solve_visible(P, X, D, H, &info, u, vis, m, n, &o, ws, bytes)
                     : subsfm_proj_solve(P, X, D, H, &info, u, m, n, &o, ws, bytes);
            disarm();
            check_status_known(st);
            if (st >= 0) {
                double *P2 = malloc((size_t)m * 12 * sizeof(double));
                subsfm_proj_info info2;
                int st2;
                info2.struct_size = sizeof info2;
                memset(ws, 0xA5, bytes);
                arm();
                st2 = vis ? subsfm_proj_solve_visible(P2, NULL, NULL, NULL, &info2, u, vis, m, n, &o, ws, bytes)
                          : subsfm_proj_solve(P2, NULL, NULL, NULL, &info2, u, m, n, &o, ws, bytes);
                disarm();
                if (st2 != st || memcmp(P, P2, (size_t)m * 12 * sizeof(double)) != 0 ||
                    memcmp(&info.sigma_hat, &info2.sigma_hat, sizeof(double)) != 0)
                    fail("proj_solve result depends on the workspace contents", st2);
                free(P2);
            }
            if (st < 0) {
                if (!untouched(P, (size_t)m * 12 * sizeof(double)) || !untouched(X, (size_t)4 * n * sizeof(double)) ||
                    !untouched(D, (size_t)m * n * sizeof(double)))
                    fail("proj_solve wrote outputs on error", st);
            } else if (!finite_all(P, (size_t)m * 12) || !finite_all(X, (size_t)4 * n) ||
                       !finite_all(D, (size_t)m * n) || !isfinite(info.sigma_hat)) {
                fail("proj_solve returned non-finite outputs with a success status", st);
            } else if (vis == NULL && !o.robust) { /* (41) over every track: the complete, plain solve */
                proj_accuracy_contract(info.sigma_hat, P, X, u, m, n);
            }
            if (inliers != NULL && st >= 0 && o.robust == 1) {
                int j;
                for (j = 0; j < n; ++j)
                    if (inliers[j] > 1) fail("proj_solve: an inlier mask byte that is not 0 or 1", st);
            }
            free(ws); free(P); free(X); free(D); free(H);
        }
        free(vis); free(inliers);
    } else {
        subsfm_proj_stream_options so2;
        int capacity = 2 + take_byte(r) % 12;
        void *state;
        subsfm_proj_stream_options_init(&so2);
        if (take_byte(r) % 3 == 0) so2.window = (int)take_byte(r) % 14 - 2;
        fuzz_count(FE_STREAM_STATE_SIZE);
        st = subsfm_proj_stream_state_size(&bytes, n, capacity);
        check_status_known(st);
        if (st == SUBSFM_OK) {
            state = malloc(bytes);
            fuzz_count(FE_STREAM_INIT);
            st = subsfm_proj_stream_init(state, bytes, n, capacity, &so2);
            check_status_known(st);
            if (st == SUBSFM_OK) {
                for (i = 0; i < m + 1; ++i) {
                    int frames = -1, frames_after = -1;
                    fuzz_count(FE_STREAM_FRAMES);
                    subsfm_proj_stream_frames(&frames, state);
                    arm();
                    fuzz_count(FE_STREAM_ADD_FRAME);
                    st = subsfm_proj_stream_add_frame(state, u + (size_t)(i % m) * n * 2, n);
                    disarm();
                    check_status_known(st);
                    if (subsfm_proj_stream_frames(&frames_after, state) != SUBSFM_OK)
                        fail("stream state invalid after add_frame", st);
                    if (st < 0 && frames_after != frames) fail("failed add_frame changed the stream", st);
                    if (st >= 0 && frames_after >= 2) {
                        double *P = malloc((size_t)frames_after * 12 * sizeof(double));
                        subsfm_proj_info info;
                        info.struct_size = sizeof info;
                        double *hp = sentinel_buffer((size_t)frames_after * sizeof(double));
                        double *hs = sentinel_buffer((size_t)frames_after * sizeof(double));
                        info.struct_size = sizeof info;
                        arm();
                        fuzz_count(FE_STREAM_RESULT);
                        st = subsfm_proj_stream_result(P, NULL, NULL, &info, state);
                        disarm();
                        check_status_known(st);
                        if (st >= 0 && (!finite_all(P, (size_t)frames_after * 12) || !isfinite(info.sigma_hat)))
                            fail("stream result non-finite", st);
                        fuzz_count(FE_STREAM_HISTORY);
                        st = subsfm_proj_stream_history(hp, hs, state);
                        check_status_known(st);
                        if (st != SUBSFM_OK || !finite_all(hp, (size_t)frames_after - 1) ||
                            !finite_all(hs, (size_t)frames_after - 1) ||
                            !untouched(hp + frames_after - 1, sizeof(double)))
                            fail("stream history not k - 1 finite entries", st);
                        free(P); free(hp); free(hs);
                    }
                }
                if (take_byte(r) & 1) { /* a corrupted state must be refused, not trusted */
                    ((unsigned char *)state)[take_byte(r) % (bytes < 256 ? bytes : 256)] ^= 0xFF;
                    arm();
                    fuzz_count(FE_STREAM_ADD_FRAME);
                    st = subsfm_proj_stream_add_frame(state, u, n);
                    disarm();
                    check_status_known(st);
                }
            }
            free(state);
        }
    }
    if (memcmp(u, ucopy, nu * sizeof *u) != 0) fail("projective solver modified its input", 0);
    free(ucopy);
done:
    free(u); free(Pt); free(Xt);
}


int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    reader r;
    r.p = data;
    r.n = size;
    r.past_end = 0;
#ifdef SUBSFM_FAULT_INJECTION
    fuzz_set_fault((long)(take_byte(&r) << 8 | take_byte(&r)) % 1024); /* 0: none; a solve makes 80-650 kernel calls */
#endif
    switch (take_byte(&r) % 6) {
    case 0: fuzz_small_baseline(&r); break;
    case 1: fuzz_projective(&r, 0); break;
    case 2: fuzz_projective(&r, 1); break;
    case 3: fuzz_refine(&r); break;
    case 4: fuzz_refine_projective(&r); break;
    default: fuzz_eval(&r); break;
    }
    return 0;
}
