/* test_smallbase_scale.c - Check suite for the structured (linear in np) steps of
 * the small-baseline solver: the depth steps against a dense eigen-decomposition
 * written here, the secular equation, points at the focus of expansion, large
 * windows recovered noise-free, and the workspace growing linearly in np. */
#include "testutil.h"
#include <stddef.h>
#include "smallbase/sb_internal.h"
#include "core/dlr.h"

/* A deterministic pseudo-random number in [-1, 1). */
static double rnd(uint64_t *s)
{
    *s = *s * 6364136223846793005ull + 1442695040888963407ull;
    return (double)(*s >> 11) / 4503599627370496.0 - 1.0;
}

/* Frame-0 points in the 90 degree field of view and the QR of their rotational flows. */
static void make_points(double *xs, double *ys, double *qr, double *qtau, double *q1, int np, uint64_t seed)
{
    size_t lwork = 0;
    double *work;
    int p;
    for (p = 0; p < np; ++p) { xs[p] = rnd(&seed); ys[p] = rnd(&seed); }
    ck_assert_int_eq(sf_sb_annihilator_lwork(np, &lwork), SUBSFM_OK);
    work = malloc(sizeof(double) * lwork);
    ck_assert_int_eq(sf_sb_annihilator_factor(qr, qtau, q1, xs, ys, np, work, lwork), SUBSFM_OK);
    free(work);
}

/* Orthonormal columns (modified Gram-Schmidt, twice) of the 2np x k matrix V. */
static void orthonormalise(double *V, int k, int np)
{
    const int m = 2 * np;
    int j, i, r, pass;
    for (j = 0; j < k; ++j) {
        double *v = V + (size_t)j * m, nrm = 0.0;
        for (pass = 0; pass < 2; ++pass)
            for (i = 0; i < j; ++i) {
                const double *u = V + (size_t)i * m;
                double d = 0.0;
                for (r = 0; r < m; ++r) d += u[r] * v[r];
                for (r = 0; r < m; ++r) v[r] -= d * u[r];
            }
        for (r = 0; r < m; ++r) nrm += v[r] * v[r];
        nrm = sqrt(nrm);
        for (r = 0; r < m; ++r) v[r] /= nrm;
    }
}

/* The dense reference of the general depth step: G = sum_w E_w^T (P - S S^T) E_w
 * formed column by column, its smallest eigenvector by dsyev (unit, sum > 0) and
 * the two smallest eigenvalues. */
static void dense_general_depths(double *zeta, double lam[2], const double *S, const double *q1,
                                 const double *xs, const double *ys, int np)
{
    const int m = 2 * np;
    double *G = calloc((size_t)np * np, sizeof(double)), *v = malloc(sizeof(double) * m);
    double *ev = malloc(sizeof(double) * np), *work, sum = 0.0;
    size_t lwork = 0;
    int w, p, q, r, j;
    for (w = 0; w < 3; ++w)
        for (q = 0; q < np; ++q) {
            /* column q of (P - S S^T) E_w, then E_w^T of it */
            memset(v, 0, sizeof(double) * m);
            if (w == 0) v[q] = -1.0;
            else if (w == 1) v[np + q] = -1.0;
            else { v[q] = xs[q]; v[np + q] = ys[q]; }
            sf_sb_project_rotation_out(v, 1, q1, np);
            for (j = 0; j < 3; ++j) {
                double d = 0.0;
                for (r = 0; r < m; ++r) d += S[r + (size_t)j * m] * v[r];
                for (r = 0; r < m; ++r) v[r] -= d * S[r + (size_t)j * m];
            }
            for (p = 0; p < np; ++p) {
                double e = w == 0 ? -v[p] : w == 1 ? -v[np + p] : xs[p] * v[p] + ys[p] * v[np + p];
                G[p + (size_t)q * np] += e;
            }
        }
    ck_assert_int_eq(sf_sym_eig_lwork('V', np, &lwork), SUBSFM_OK);
    work = malloc(sizeof(double) * lwork);
    ck_assert_int_eq(sf_sym_eig('V', np, G, np, ev, work, lwork), SUBSFM_OK);
    for (p = 0; p < np; ++p) sum += G[p];
    for (p = 0; p < np; ++p) zeta[p] = sum < 0.0 ? -G[p] : G[p];
    lam[0] = ev[0];
    lam[1] = ev[1];
    free(G); free(v); free(ev); free(work);
}

/* max_p |a_p - b_p| for unit vectors a, b. */
static double vec_diff(const double *a, const double *b, int np) { return tu_max_abs_diff(a, b, (size_t)np); }

START_TEST(general_depth_step_matches_the_dense_eigenvector)
{
    /* S: the exact P Phi(zeta*) columns (noise-free: eigenvalue 0) plus a
     * perturbation of growing size (the noisy case) */
    static const double eps[4] = { 0.0, 1e-6, 1e-3, 3e-2 };
    const int np = 60, m = 2 * np;
    double xs[60], ys[60], qr[360], qtau[3], q1[360], zeta_true[60], S[360], zeta[60], ref[60], lam[2];
    double *scratch;
    size_t doubles = 0;
    uint64_t seed = 11;
    int e, p, c;
    make_points(xs, ys, qr, qtau, q1, np, 3);
    ck_assert_int_eq(sf_sb_depth_scratch(np, 3, &doubles), SUBSFM_OK);
    scratch = malloc(sizeof(double) * doubles);
    for (p = 0; p < np; ++p) zeta_true[p] = 1.0 / (100.0 + 300.0 * (0.5 + 0.5 * rnd(&seed)));
    for (e = 0; e < 4; ++e) {
        double n = 0.0;
        for (p = 0; p < np; ++p) {
            S[p] = -zeta_true[p];              S[np + p] = 0.0;
            S[m + p] = 0.0;                    S[m + np + p] = -zeta_true[p];
            S[2 * m + p] = xs[p] * zeta_true[p]; S[2 * m + np + p] = ys[p] * zeta_true[p];
        }
        for (c = 0; c < 3 * m; ++c) S[c] += eps[e] * 0.01 * rnd(&seed);
        sf_sb_project_rotation_out(S, 3, q1, np);
        orthonormalise(S, 3, np);
        ck_assert_int_eq(sf_sb_inverse_depths_general(zeta, S, q1, xs, ys, np, scratch, doubles), SUBSFM_OK);
        dense_general_depths(ref, lam, S, q1, xs, ys, np);
        ck_assert_msg(vec_diff(zeta, ref, np) < 1e-9, "eps %g: |zeta - dense| = %g (lambda %g %g)", eps[e],
                      vec_diff(zeta, ref, np), lam[0], lam[1]);
        if (e == 0) {
            for (p = 0; p < np; ++p) n += zeta_true[p] * zeta_true[p];
            for (p = 0; p < np; ++p) ref[p] = zeta_true[p] / sqrt(n);
            ck_assert_msg(vec_diff(zeta, ref, np) < 1e-13, "noise-free: %g", vec_diff(zeta, ref, np));
        }
        /* started from the answer, the same vector */
        ck_assert_int_eq(sf_sb_inverse_depths_general_from(ref, zeta, S, q1, xs, ys, np, scratch, doubles), SUBSFM_OK);
        ck_assert(vec_diff(zeta, ref, np) < 1e-10);
    }
    free(scratch);
}
END_TEST

/* G = D - J J^T formed densely; its smallest eigenvalue and vector (sum > 0). */
static double dense_smallest(double *z, const double *D, const double *J, int np, int c)
{
    double *G = malloc(sizeof(double) * np * np), *ev = malloc(sizeof(double) * np), *work, sum = 0.0, l0;
    size_t lwork = 0;
    int p, q, a;
    for (q = 0; q < np; ++q)
        for (p = 0; p < np; ++p) {
            double s = p == q ? D[p] : 0.0;
            for (a = 0; a < c; ++a) s -= J[p + a * np] * J[q + a * np];
            G[p + q * np] = s;
        }
    ck_assert_int_eq(sf_sym_eig_lwork('V', np, &lwork), SUBSFM_OK);
    work = malloc(sizeof(double) * lwork);
    ck_assert_int_eq(sf_sym_eig('V', np, G, np, ev, work, lwork), SUBSFM_OK);
    for (p = 0; p < np; ++p) sum += G[p];
    for (p = 0; p < np; ++p) z[p] = sum < 0.0 ? -G[p] : G[p];
    l0 = ev[0];
    free(G); free(ev); free(work);
    return l0;
}

/* The depth steps' use of sf_dlr_smallest_eigpair: Y = diag(dh) J, rows with
 * dh = 0 left out, no lower bound. */
static subsfm_status secular_smallest(double *z, const double *Y, const double *D, const double *dh, int np,
                                      int c, double *M, double *ev, double *work, size_t lwork)
{
    const sf_dlr_matrix g = { np, c, D, Y, dh, -HUGE_VAL, 1e-14 };
    const sf_dlr_scratch s = { M, ev, work, lwork };
    return sf_dlr_smallest_eigpair(z, NULL, &g, &s);
}

START_TEST(secular_equation_gives_the_smallest_eigenpair)
{
    /* random D > 0 and J, a well separated and a near-double smallest eigenvalue,
     * and a point left out (dh = 0) */
    enum { np = 40, c = 6 };
    double D[np], J[np * c], Y[np * c], dh[np], z[np], ref[np], M[c * c], ev[c], *work;
    size_t lwork = 0;
    uint64_t seed = 5;
    int trial, p, a;
    ck_assert_int_eq(sf_sym_eig_lwork('V', c, &lwork), SUBSFM_OK);
    work = malloc(sizeof(double) * lwork);
    for (trial = 0; trial < 3; ++trial) {
        double n = 0.0, sum = 0.0, l0, shift = trial == 1 ? 1e-3 : 0.0;
        for (p = 0; p < np; ++p) D[p] = 1.0 + 0.5 * rnd(&seed);
        for (a = 0; a < c * np; ++a) J[a] = 0.3 * rnd(&seed);
        if (trial == 2) {
            /* two columns spanning nearly the same large direction: a near-double
             * smallest eigenvalue */
            for (p = 0; p < np; ++p) { J[p] = 0.9; J[p + np] = 0.9 * (1.0 + 1e-7 * rnd(&seed)); }
        }
        for (p = 0; p < np; ++p) {
            dh[p] = 1.0 / sqrt(D[p] + shift);
            for (a = 0; a < c; ++a) Y[p + a * np] = dh[p] * J[p + a * np];
        }
        ck_assert_int_eq(secular_smallest(z, Y, D, dh, np, c, M, ev, work, lwork), SUBSFM_OK);
        l0 = dense_smallest(ref, D, J, np, c);
        for (p = 0; p < np; ++p) { n += z[p] * z[p]; sum += z[p]; }
        n = sqrt(n);
        for (p = 0; p < np; ++p) z[p] /= sum < 0.0 ? -n : n;
        {
            /* the residual |G z - l0 z| (the vector itself is ill-determined when
             * the eigenvalue is near-double) */
            double res = 0.0;
            for (p = 0; p < np; ++p) {
                double g = (D[p] - l0) * z[p];
                int q;
                for (q = 0; q < np; ++q)
                    for (a = 0; a < c; ++a) g -= J[p + a * np] * J[q + a * np] * z[q];
                res = fmax(res, fabs(g));
            }
            ck_assert_msg(res < 1e-13, "trial %d residual %g", trial, res);
        }
        if (trial < 2) ck_assert_msg(vec_diff(z, ref, np) < 1e-12, "trial %d %g", trial, vec_diff(z, ref, np));
    }
    {
        /* the noise-free case: G z0 = 0 exactly (j_1 = D z0 / |D^1/2 z0|, the other
         * columns small and orthogonal to z0): lambda = 0 found at once, z = z0 */
        double z0[np], dz = 0.0, n0 = 0.0, n = 0.0, sum = 0.0;
        for (p = 0; p < np; ++p) {
            z0[p] = 1.0 + 0.5 * rnd(&seed);
            D[p] = 1.0 + 0.5 * rnd(&seed);
            dz += D[p] * z0[p] * z0[p];
            n0 += z0[p] * z0[p];
        }
        for (p = 0; p < np; ++p) J[p] = D[p] * z0[p] / sqrt(dz);
        for (a = 1; a < c; ++a) {
            double proj = 0.0;
            for (p = 0; p < np; ++p) J[p + a * np] = 0.05 * rnd(&seed);
            for (p = 0; p < np; ++p) proj += J[p + a * np] * z0[p];
            for (p = 0; p < np; ++p) J[p + a * np] -= proj * z0[p] / n0;
        }
        for (p = 0; p < np; ++p) {
            dh[p] = 1.0 / sqrt(D[p]);
            for (a = 0; a < c; ++a) Y[p + a * np] = dh[p] * J[p + a * np];
        }
        ck_assert_int_eq(secular_smallest(z, Y, D, dh, np, c, M, ev, work, lwork), SUBSFM_OK);
        for (p = 0; p < np; ++p) { n += z[p] * z[p]; sum += z[p]; }
        n = sqrt(n) * (sum < 0.0 ? -1.0 : 1.0);
        for (p = 0; p < np; ++p) { z[p] /= n; ref[p] = z0[p] / sqrt(n0); }
        ck_assert_msg(vec_diff(z, ref, np) < 1e-14, "noise-free: %g", vec_diff(z, ref, np));
    }
    /* a point left out: z_p = 0 and the rest is the eigenvector of the others */
    dh[7] = 0.0;
    ck_assert_int_eq(secular_smallest(z, Y, D, dh, np, c, M, ev, work, lwork), SUBSFM_OK);
    ck_assert_double_eq(z[7], 0.0);
    for (p = 0; p < np; ++p) dh[p] = 0.0;
    ck_assert_int_eq(secular_smallest(z, Y, D, dh, np, c, M, ev, work, lwork), SUBSFM_ERR_DEGENERATE);
    free(work);
}
END_TEST

START_TEST(depth_step_leaves_out_a_point_at_the_focus_of_expansion)
{
    /* linear motion along the optical axis, t = (0, 0, 1): the point at the image
     * centre has B(t) row 0, so G has a zero row and column; the others follow
     * the eigenvector of G without that point and the point gets their mean */
    const int np = 30, m = 2 * np;
    static const double t[3] = { 0.0, 0.0, 1.0 };
    double xs[30], ys[30], qr[180], qtau[3], q1[180], zeta_true[30], u[60], zeta[30], c, *scratch;
    double ref[30], mean = 0.0, n = 0.0;
    size_t doubles = 0;
    uint64_t seed = 9;
    int p;
    make_points(xs, ys, qr, qtau, q1, np, 4);
    xs[5] = 0.0;
    ys[5] = 0.0;
    {
        size_t lwork = 0;
        double *work;
        ck_assert_int_eq(sf_sb_annihilator_lwork(np, &lwork), SUBSFM_OK);
        work = malloc(sizeof(double) * lwork);
        ck_assert_int_eq(sf_sb_annihilator_factor(qr, qtau, q1, xs, ys, np, work, lwork), SUBSFM_OK);
        free(work);
    }
    for (p = 0; p < np; ++p) zeta_true[p] = 1.0 / (100.0 + 300.0 * (0.5 + 0.5 * rnd(&seed)));
    /* u = P B(t) zeta_true, normalised: the noise-free flow direction */
    for (p = 0; p < np; ++p) { u[p] = zeta_true[p] * xs[p]; u[np + p] = zeta_true[p] * ys[p]; }
    sf_sb_project_rotation_out(u, 1, q1, np);
    orthonormalise(u, 1, np);
    ck_assert_int_eq(sf_sb_depth_scratch(np, 4, &doubles), SUBSFM_OK);
    scratch = malloc(sizeof(double) * doubles);
    ck_assert_int_eq(sf_sb_inverse_depths_given_directions(zeta, &c, t, 1, u, q1, xs, ys, np, scratch, doubles),
                     SUBSFM_OK);
    for (p = 0; p < np; ++p)
        if (p != 5) { mean += zeta_true[p]; }
    mean /= np - 1;
    for (p = 0; p < np; ++p) { ref[p] = p == 5 ? mean : zeta_true[p]; n += ref[p] * ref[p]; }
    for (p = 0; p < np; ++p) ref[p] /= sqrt(n);
    ck_assert_msg(vec_diff(zeta, ref, np) < 1e-13, "%g", vec_diff(zeta, ref, np));
    ck_assert(c > 0.0);
    (void)m;
    free(scratch);
}
END_TEST


/* A solve of x[nf][np][2]; returns the status. */
static int solve_window(double *R, double *T, double *Z, subsfm_sb_report *rep, const double *x, int nf, int np,
                        const subsfm_sb_options *o)
{
    size_t bytes = 0;
    tu_buffer ws;
    int st;
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, nf, np, o), SUBSFM_OK);
    ws = tu_alloc(bytes, 0);
    subsfm_sb_report_init(rep);
    st = subsfm_sb_solve(R, T, Z, rep, x, nf, np, NULL, o, ws.ptr, bytes);
    tu_free(&ws);
    return st;
}

/* Linear motion along the optical axis (T^i = (0, 0, c_i)) with point 0 at the
 * image centre, the focus of expansion of every translation; small rotations. */
static void foe_scene(double *x, double *R, double *T, double *Z, int nf, int np, uint64_t seed)
{
    int i, p;
    for (p = 0; p < np; ++p) {
        Z[p] = 100.0 + 300.0 * (0.5 + 0.5 * rnd(&seed));
        x[2 * p] = p == 0 ? 0.0 : rnd(&seed);
        x[2 * p + 1] = p == 0 ? 0.0 : rnd(&seed);
    }
    for (i = 0; i < nf; ++i) {
        double w[3];
        T[3 * i] = T[3 * i + 1] = 0.0;
        T[3 * i + 2] = i == 0 ? 0.0 : 15.0 * rnd(&seed);
        w[0] = 0.03 * rnd(&seed); w[1] = 0.03 * rnd(&seed); w[2] = 0.03 * rnd(&seed);
        if (i == 0) w[0] = w[1] = w[2] = 0.0;
        sf_rotation_exp(R + 9 * i, w);
        for (p = 0; p < np && i > 0; ++p) {
            /* (1): x^i ~ R^i (Z x - T^i) */
            double X[3] = { Z[p] * x[2 * p], Z[p] * x[2 * p + 1], Z[p] }, v[3];
            X[2] -= T[3 * i + 2];
            sf_mat3_apply(v, R + 9 * i, X);
            x[(size_t)2 * (i * np + p)] = v[0] / v[2];
            x[(size_t)2 * (i * np + p) + 1] = v[1] / v[2];
        }
    }
}

START_TEST(solve_with_a_point_at_the_focus_of_expansion)
{
    /* linear motion, forced and automatic: every other point exact, the one at
     * the focus of expansion (depth unobservable) gets a positive finite depth */
    enum { np = 24, nf = 6 };
    static const int motions[2] = { SUBSFM_MOTION_LINEAR, SUBSFM_MOTION_AUTO };
    double x[nf * np * 2], R[nf * 9], T[nf * 3], Z[np], Re[nf * 9], Te[nf * 3], Ze[np];
    subsfm_sb_options o;
    subsfm_sb_report rep;
    int k, p;
    foe_scene(x, R, T, Z, nf, np, 21);
    for (k = 0; k < 2; ++k) {
        double er, et, ez, zs = 0.0, ts = 0.0;
        subsfm_sb_options_init(&o);
        o.motion = motions[k];
        ck_assert_int_eq(solve_window(Re, Te, Ze, &rep, x, nf, np, &o), SUBSFM_OK);
        ck_assert_int_eq(rep.motion, SUBSFM_MOTION_LINEAR);
        ck_assert(Ze[0] > 0.0 && isfinite(Ze[0]));
        /* the depths of the others with the scale of their mean */
        for (p = 1; p < np; ++p) zs += Ze[p] / Z[p];
        zs /= np - 1;
        ez = 0.0;
        for (p = 1; p < np; ++p) ez = fmax(ez, fabs(Ze[p] / (zs * Z[p]) - 1.0));
        ck_assert_int_eq(subsfm_rotation_error_mean(&er, R, Re, nf), SUBSFM_OK);
        for (p = 3; p < 3 * nf; ++p) ts = fmax(ts, fabs(Te[p] / zs - T[p]));
        et = ts / 15.0;
        ck_assert_msg(er < 1e-8 && et < 1e-9 && ez < 1e-9, "motion %d: %g %g %g", motions[k], er, et, ez);
    }
}
END_TEST

/* The dense reference of one undamped Gauss-Newton step of sf_sb_refit: the
 * Jacobian Jm = [P B(t_k) | P Phi d t_k / d m] of the residuals a_k - P B(t_k) zeta
 * formed column by column, N = Jm^T Jm with the gauge penalties of the refit
 * (FREE: mu = the mean diagonal of the Schur complement onto zeta; BASIS: mu =
 * the mean diagonal of N, and the V gauge), delta = N^-1 Jm^T r. theta = [zeta | m]. */
static void dense_refit_step(double *delta, const double *theta, int mode, int rb, const double *A,
                             const double *q1, const double *xs, const double *ys, int np, int n)
{
    const int m2 = 2 * np, qm = mode == SF_SB_REFIT_FREE ? 3 * n : 3 * rb + rb * n, q = np + qm, rows = m2 * n;
    double *J = calloc((size_t)rows * q, sizeof(double)), *r = malloc(sizeof(double) * rows);
    double *N = malloc(sizeof(double) * q * q), *g = malloc(sizeof(double) * q), *Tw = malloc(sizeof(double) * 3 * n);
    double *phi = malloc(sizeof(double) * 3 * m2), mu = 0.0, zn = 0.0;
    int k, p, a, i, j;
    for (k = 0; k < n; ++k)
        for (a = 0; a < 3; ++a)
            if (mode == SF_SB_REFIT_FREE) {
                Tw[3 * k + a] = theta[np + 3 * k + a];
            } else {
                Tw[3 * k + a] = 0.0;
                for (j = 0; j < rb; ++j) Tw[3 * k + a] += theta[np + 3 * j + a] * theta[np + 3 * rb + rb * k + j];
            }
    for (p = 0; p < np; ++p) {
        phi[p] = -theta[p]; phi[np + p] = 0.0;
        phi[m2 + p] = 0.0; phi[m2 + np + p] = -theta[p];
        phi[2 * m2 + p] = xs[p] * theta[p]; phi[2 * m2 + np + p] = ys[p] * theta[p];
    }
    sf_sb_project_rotation_out(phi, 3, q1, np);
    for (k = 0; k < n; ++k) {
        const double *t = Tw + 3 * k;
        double *rk = r + (size_t)k * m2;
        for (p = 0; p < np; ++p) {
            double *col = J + (size_t)p * rows + (size_t)k * m2;
            col[p] = t[2] * xs[p] - t[0];
            col[np + p] = t[2] * ys[p] - t[1];
            sf_sb_project_rotation_out(col, 1, q1, np);
        }
        for (i = 0; i < m2; ++i) {
            double v = 0.0;
            for (p = 0; p < np; ++p) v += J[(size_t)p * rows + (size_t)k * m2 + i] * theta[p];
            rk[i] = A[(size_t)k * m2 + i] - v;
        }
        for (i = 0; i < m2; ++i)
            for (a = 0; a < 3; ++a) {
                if (mode == SF_SB_REFIT_FREE) {
                    J[(size_t)(np + 3 * k + a) * rows + (size_t)k * m2 + i] = phi[i + a * m2];
                } else {
                    for (j = 0; j < rb; ++j) { /* d(V m_k)/dV_aj = m_kj e_a, d(V m_k)/dm_kj = V_j */
                        J[(size_t)(np + 3 * j + a) * rows + (size_t)k * m2 + i] = phi[i + a * m2] * theta[np + 3 * rb + rb * k + j];
                        J[(size_t)(np + 3 * rb + rb * k + j) * rows + (size_t)k * m2 + i] += phi[i + a * m2] * theta[np + 3 * j + a];
                    }
                }
            }
    }
    for (j = 0; j < q; ++j) {
        for (i = 0; i < q; ++i) {
            double v = 0.0;
            int row;
            for (row = 0; row < rows; ++row) v += J[(size_t)i * rows + row] * J[(size_t)j * rows + row];
            N[i + j * q] = v;
        }
        g[j] = 0.0;
        for (i = 0; i < rows; ++i) g[j] += J[(size_t)j * rows + i] * r[i];
    }
    if (mode == SF_SB_REFIT_FREE) {
        /* diag of N_zz - sum_k N_z,k A3^-1 N_k,z */
        double A3[9], A3i[9];
        for (a = 0; a < 9; ++a) A3[a] = N[(np + a / 3) + (np + a % 3) * q];
        {
            double det = A3[0] * (A3[4] * A3[8] - A3[5] * A3[7]) - A3[3] * (A3[1] * A3[8] - A3[2] * A3[7]) +
                         A3[6] * (A3[1] * A3[5] - A3[2] * A3[4]);
            A3i[0] = (A3[4] * A3[8] - A3[5] * A3[7]) / det; A3i[3] = (A3[6] * A3[5] - A3[3] * A3[8]) / det;
            A3i[6] = (A3[3] * A3[7] - A3[6] * A3[4]) / det; A3i[1] = (A3[7] * A3[2] - A3[1] * A3[8]) / det;
            A3i[4] = (A3[0] * A3[8] - A3[6] * A3[2]) / det; A3i[7] = (A3[6] * A3[1] - A3[0] * A3[7]) / det;
            A3i[2] = (A3[1] * A3[5] - A3[4] * A3[2]) / det; A3i[5] = (A3[3] * A3[2] - A3[0] * A3[5]) / det;
            A3i[8] = (A3[0] * A3[4] - A3[3] * A3[1]) / det;
        }
        for (p = 0; p < np; ++p) {
            double d = N[p + p * q];
            for (k = 0; k < n; ++k) {
                double e[3];
                for (a = 0; a < 3; ++a) e[a] = N[p + (np + 3 * k + a) * q];
                for (a = 0; a < 3; ++a)
                    for (i = 0; i < 3; ++i) d -= e[a] * A3i[a + 3 * i] * e[i];
            }
            mu += d;
        }
        mu /= np;
    } else {
        for (i = 0; i < q; ++i) mu += N[i + i * q];
        mu /= q;
        {
            /* the GL(r) gauge of (V, M): mu V V^T / |V|^2 on each column block of V */
            double vn = 0.0, vv;
            int b;
            for (a = 0; a < 3 * rb; ++a) vn += theta[np + a] * theta[np + a];
            for (b = 0; b < rb; ++b)
                for (a = 0; a < 3; ++a)
                    for (i = 0; i < 3; ++i) {
                        for (j = 0, vv = 0.0; j < rb; ++j) vv += theta[np + 3 * j + a] * theta[np + 3 * j + i];
                        N[(np + 3 * b + a) + (np + 3 * b + i) * q] += mu * vv / vn;
                    }
        }
    }
    for (p = 0; p < np; ++p) zn += theta[p] * theta[p];
    for (i = 0; i < np; ++i)
        for (j = 0; j < np; ++j) N[i + j * q] += mu * theta[i] * theta[j] / zn;
    ck_assert_int_eq(sf_cholesky(q, N, q), SUBSFM_OK);
    ck_assert_int_eq(sf_cholesky_solve(q, 1, N, q, g, q), SUBSFM_OK);
    memcpy(delta, g, sizeof(double) * q);
    free(J); free(r); free(N); free(g); free(Tw); free(phi);
}

START_TEST(refit_step_matches_the_dense_normal_equations)
{
    /* one step from a perturbed start, FREE (general), BASIS r = 1 (linear)
     * and BASIS r = 2 (planar), against the dense Gauss-Newton step formed here */
    enum { np = 30, n = 5 };
    static const int modes[3] = { SF_SB_REFIT_FREE, SF_SB_REFIT_BASIS, SF_SB_REFIT_BASIS }, ranks[3] = { 3, 1, 2 };
    const int m2 = 2 * np;
    double xs[np], ys[np], qr[6 * np], qtau[3], q1[6 * np], zeta[np], T[3 * n], A[2 * np * n];
    double theta[np + 3 * n + 6], start[np + 3 * n + 6], delta[np + 3 * n + 6], Tw[3 * n], z1[np], V[6], M[2 * n], cost, *scratch;
    size_t doubles = 0;
    uint64_t seed = 77;
    int c, p, k, a, i, b;
    make_points(xs, ys, qr, qtau, q1, np, 6);
    for (p = 0; p < np; ++p) zeta[p] = 1.0 + 0.5 * rnd(&seed);
    for (c = 0; c < 3; ++c) {
        const int mode = modes[c], rb = ranks[c], qm = mode == SF_SB_REFIT_FREE ? 3 * n : 3 * rb + rb * n;
        double worst = 0.0, scale = 0.0, V0[6] = { 0.3, 0.4, 0.5, -0.2, 0.1, 0.35 }, M0[2 * n];
        for (k = 0; k < n; ++k)
            for (b = 0; b < 2; ++b) M0[2 * k + b] = b == 0 ? 0.05 + 0.1 * (k + 1) / n : 0.08 * ((k % 3) - 1.0);
        for (k = 0; k < n; ++k)
            for (a = 0; a < 3; ++a) {
                if (mode == SF_SB_REFIT_FREE) {
                    T[3 * k + a] = 0.1 * rnd(&seed);
                } else {
                    T[3 * k + a] = 0.0;
                    for (b = 0; b < rb; ++b) T[3 * k + a] += V0[3 * b + a] * M0[2 * k + b];
                }
            }
        /* A = P B(t_k) zeta + noise, in range(P) */
        for (k = 0; k < n; ++k) {
            double *ak = A + (size_t)k * m2;
            for (p = 0; p < np; ++p) {
                ak[p] = zeta[p] * (T[3 * k + 2] * xs[p] - T[3 * k]) + 1e-3 * rnd(&seed);
                ak[np + p] = zeta[p] * (T[3 * k + 2] * ys[p] - T[3 * k + 1]) + 1e-3 * rnd(&seed);
            }
            sf_sb_project_rotation_out(ak, 1, q1, np);
        }
        for (p = 0; p < np; ++p) start[p] = zeta[p] * (1.0 + 0.02 * rnd(&seed));
        if (mode == SF_SB_REFIT_FREE) {
            for (i = 0; i < 3 * n; ++i) start[np + i] = T[i] + 0.002 * rnd(&seed);
        } else {
            for (i = 0; i < 3 * rb; ++i) start[np + i] = V0[i] * (1.0 + 0.02 * rnd(&seed));
            for (k = 0; k < n; ++k)
                for (b = 0; b < rb; ++b) start[np + 3 * rb + rb * k + b] = M0[2 * k + b] * (1.0 + 0.02 * rnd(&seed));
        }
        ck_assert_int_eq(sf_sb_refit_scratch(np, n, mode, rb, &doubles), SUBSFM_OK);
        scratch = malloc(sizeof(double) * doubles);
        memcpy(z1, start, sizeof z1);
        if (mode == SF_SB_REFIT_FREE) {
            memcpy(Tw, start + np, sizeof Tw);
            ck_assert_int_eq(sf_sb_refit(z1, NULL, Tw, Tw, &cost, mode, 3, 1, A, q1, xs, ys, np, n, scratch, doubles), SUBSFM_OK);
            memcpy(theta + np, Tw, sizeof Tw);
        } else {
            memcpy(V, start + np, sizeof(double) * 3 * rb);
            memcpy(M, start + np + 3 * rb, sizeof(double) * rb * n);
            ck_assert_int_eq(sf_sb_refit(z1, V, M, Tw, &cost, mode, rb, 1, A, q1, xs, ys, np, n, scratch, doubles), SUBSFM_OK);
            memcpy(theta + np, V, sizeof(double) * 3 * rb);
            memcpy(theta + np + 3 * rb, M, sizeof(double) * rb * n);
        }
        memcpy(theta, z1, sizeof z1);
        dense_refit_step(delta, start, mode, rb, A, q1, xs, ys, np, n);
        for (i = 0; i < np + qm; ++i) {
            worst = fmax(worst, fabs(theta[i] - start[i] - delta[i]));
            scale = fmax(scale, fabs(delta[i]));
        }
        ck_assert_msg(scale > 1e-4 && worst < 1e-10 * (1.0 + scale), "mode %d r %d: step %g, difference %g", mode, rb,
                      scale, worst);
        free(scratch);
    }
}
END_TEST

static size_t ws_bytes(int nf, int np, int motion, int method)
{
    subsfm_sb_options o;
    size_t bytes = 0;
    subsfm_sb_options_init(&o);
    o.motion = motion;
    o.method = method;
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, nf, np, &o), SUBSFM_OK);
    return bytes;
}

START_TEST(workspace_grows_linearly_in_np)
{
    /* every configuration, the planar methods included: size(2 np) < 2.1 size(np) + c */
    static const int cases[9][2] = {
        { SUBSFM_MOTION_GENERAL, SUBSFM_SB_METHOD_AUTO }, { SUBSFM_MOTION_LINEAR, SUBSFM_SB_METHOD_AUTO },
        { SUBSFM_MOTION_AUTO, SUBSFM_SB_METHOD_GENERAL }, { SUBSFM_MOTION_AUTO, SUBSFM_SB_METHOD_LINEAR_MOTION },
        { SUBSFM_MOTION_AUTO, SUBSFM_SB_METHOD_AUTO }, { SUBSFM_MOTION_AUTO, SUBSFM_SB_METHOD_HYBRID },
        { SUBSFM_MOTION_AUTO, SUBSFM_SB_METHOD_MULTIPLE_B }, { SUBSFM_MOTION_AUTO, SUBSFM_SB_METHOD_SINGLE_B },
        { SUBSFM_MOTION_AUTO, SUBSFM_SB_METHOD_INTERSECTION }
    };
    int c, np;
    for (c = 0; c < 9; ++c) {
        size_t c0 = ws_bytes(8, 20, cases[c][0], cases[c][1]);
        for (np = 20; np <= 200000; np *= 2) {
            size_t a = ws_bytes(8, np, cases[c][0], cases[c][1]), b = ws_bytes(8, 2 * np, cases[c][0], cases[c][1]);
            ck_assert_msg((double)b < 2.1 * (double)a + (double)c0, "case %d np %d: %zu -> %zu", c, np, a, b);
        }
        /* about 1 KiB per point with 8 frames (2 KiB with a planar method) */
        ck_assert_uint_lt(ws_bytes(8, 100000, cases[c][0], cases[c][1]), (size_t)(c < 4 ? 1200 : 2400) * 100000);
    }
    /* the default solve up to its limit: candidates and refinement, about 4 KB
     * per point; above it the paper's path */
    ck_assert_uint_lt(ws_bytes(8, SUBSFM_SB_DEFAULT_SOLVE_MAX_POINTS, SUBSFM_MOTION_AUTO, SUBSFM_SB_METHOD_AUTO),
                      (size_t)4500 * SUBSFM_SB_DEFAULT_SOLVE_MAX_POINTS);
    ck_assert_uint_lt(ws_bytes(8, SUBSFM_SB_DEFAULT_SOLVE_MAX_POINTS + 1, SUBSFM_MOTION_AUTO, SUBSFM_SB_METHOD_AUTO),
                      (size_t)2400 * (SUBSFM_SB_DEFAULT_SOLVE_MAX_POINTS + 1));
}
END_TEST

START_TEST(size_limits_by_method)
{
    /* every method: 2 np nf <= INT_MAX and np <= 10^8 (the planar methods had
     * np + 3 nf <= 46340 while they were dense) */
    subsfm_sb_options o;
    size_t bytes = 0;
    int m;
    subsfm_sb_options_init(&o);
    for (m = SUBSFM_SB_METHOD_SINGLE_B; m <= SUBSFM_SB_METHOD_HYBRID; ++m) {
        o.method = m;
        ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, 8, 46341 - 24, &o), SUBSFM_OK);
        ck_assert_uint_lt(bytes, (size_t)2400 * 46341);
    }
    o.method = SUBSFM_SB_METHOD_AUTO;
    o.motion = SUBSFM_MOTION_PLANAR;
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, 8, 1000000, &o), SUBSFM_OK);
    o.motion = SUBSFM_MOTION_AUTO;
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, 8, 1000000, &o), SUBSFM_OK);
    o.motion = SUBSFM_MOTION_GENERAL;
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, 8, 1000000, &o), SUBSFM_OK);
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, 8, 100000000, &o), TU_OK_IF_64BIT);
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, 8, 100000001, &o), SUBSFM_ERR_BAD_SIZE);
    o.motion = SUBSFM_MOTION_AUTO;
    o.method = SUBSFM_SB_METHOD_HYBRID;
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, 8, 100000001, &o), SUBSFM_ERR_BAD_SIZE);
    /* 2 np nf: 2 * 2^20 * 1024 = 2^31 */
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, 1023, 1 << 20, &o), TU_OK_IF_64BIT);
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, 1024, 1 << 20, &o), SUBSFM_ERR_BAD_SIZE);
    o.method = SUBSFM_SB_METHOD_AUTO;
    o.motion = SUBSFM_MOTION_LINEAR;
    ck_assert_int_eq(subsfm_sb_workspace_size(&bytes, 8, 1000000, &o), SUBSFM_OK);
}
END_TEST

/* A Table 1 scene of np points and nf frames (tau 0.15-0.25), noise-free, solved
 * with `motion`: the report's motion and method, and errors (degrees) below tol. */
static void solve_large(int np, int nf, int motion, int scene_motion, double tol, int expect_motion,
                        int expect_method)
{
    subsfm_sb_scene_options so;
    subsfm_sb_options o;
    subsfm_sb_report rep;
    double *x = malloc(sizeof(double) * 2 * nf * np), *Z = malloc(sizeof(double) * np), *Ze = malloc(sizeof(double) * np);
    double R[9 * 16], T[3 * 16], Re[9 * 16], Te[3 * 16], er, et, ez;
    subsfm_sb_scene_options_init(&so);
    so.np = np;
    so.nf = nf;
    so.motion = scene_motion;
    so.tau_min = 0.15;
    so.tau_max = 0.25;
    so.seed = 4242;
    ck_assert_int_eq(subsfm_sb_scene_generate(x, R, T, Z, NULL, NULL, &so), SUBSFM_OK);
    subsfm_sb_options_init(&o);
    o.motion = motion;
    ck_assert_int_eq(solve_window(Re, Te, Ze, &rep, x, nf, np, &o), SUBSFM_OK);
    ck_assert_int_eq(rep.motion, expect_motion);
    ck_assert_int_eq(rep.method, expect_method);
    ck_assert_int_eq(subsfm_rotation_error_mean(&er, R, Re, nf), SUBSFM_OK);
    ck_assert_int_eq(subsfm_translation_error(&et, T, Te, nf), SUBSFM_OK);
    ck_assert_int_eq(subsfm_depth_error(&ez, Z, Ze, np), SUBSFM_OK);
    ck_assert_msg(er < tol && et < tol && ez < tol, "np %d motion %d: %g %g %g", np, motion, er, et, ez);
    if (getenv("SCALE_VERBOSE")) fprintf(stderr, "np %d motion %d: %g %g %g\n", np, motion, er, et, ez);
    free(x); free(Z); free(Ze);
}

START_TEST(large_windows_noise_free)
{
    /* 5000 points: general (forced and automatic) and linear motion to near
     * machine precision (errors in degrees) */
    solve_large(5000, 8, SUBSFM_MOTION_GENERAL, SUBSFM_MOTION_GENERAL, 1e-8, SUBSFM_MOTION_GENERAL, SUBSFM_SB_METHOD_GENERAL);
    solve_large(5000, 8, SUBSFM_MOTION_AUTO, SUBSFM_MOTION_GENERAL, 1e-8, SUBSFM_MOTION_GENERAL, SUBSFM_SB_METHOD_GENERAL);
    solve_large(5000, 8, SUBSFM_MOTION_LINEAR, SUBSFM_MOTION_LINEAR, 1e-8, SUBSFM_MOTION_LINEAR, SUBSFM_SB_METHOD_LINEAR);
}
END_TEST

START_TEST(auto_planar_with_many_points_uses_hybrid)
{
    /* planar motion with 5000 points (AUTO gave LINEAR_MOTION above 1000 while
     * the planar methods were dense): detected as planar and solved by HYBRID,
     * exact without noise, in a workspace linear in np */
    solve_large(5000, 8, SUBSFM_MOTION_AUTO, SUBSFM_MOTION_PLANAR, 1e-6, SUBSFM_MOTION_PLANAR, SUBSFM_SB_METHOD_HYBRID);
    solve_large(5000, 8, SUBSFM_MOTION_PLANAR, SUBSFM_MOTION_PLANAR, 1e-6, SUBSFM_MOTION_PLANAR, SUBSFM_SB_METHOD_HYBRID);
}
END_TEST

static Suite *scale_suite(void)
{
    Suite *s = suite_create("smallbase_scale");
    TCase *tc = tcase_create("smallbase_scale");
    tcase_set_timeout(tc, 120);
    tcase_add_test(tc, general_depth_step_matches_the_dense_eigenvector);
    tcase_add_test(tc, secular_equation_gives_the_smallest_eigenpair);
    tcase_add_test(tc, depth_step_leaves_out_a_point_at_the_focus_of_expansion);
    tcase_add_test(tc, solve_with_a_point_at_the_focus_of_expansion);
    tcase_add_test(tc, refit_step_matches_the_dense_normal_equations);
    tcase_add_test(tc, workspace_grows_linearly_in_np);
    tcase_add_test(tc, size_limits_by_method);
    tcase_add_test(tc, large_windows_noise_free);
    tcase_add_test(tc, auto_planar_with_many_points_uses_hybrid);
    suite_add_tcase(s, tc);
    return s;
}

int main(void) { return tu_run_suite(scale_suite()); }
