/* sb_refit.c - the translations for fixed depths and the cost of (4), the
 * safeguarded Gauss-Newton refit of (4) over zeta and Tw (the loop; its step
 * is the structured one of sb_refit_structured.c), and the gauge, change and
 * residual measures. */
#include "smallbase/sb_internal.h"
#include "smallbase/sb_refit.h"
#include "core/linalg.h"
#include <math.h>
#include <string.h>

/* ---- Translations for fixed depths, cost ---------------------------------------------------- */

/* Phi(zeta) (2np x 3, ld 2np), then projected: P Phi(zeta). */
void sf_sb_projected_phi(double *phi, const double *zeta, const double *q1, const double *xs,
                          const double *ys, int np)
{
    const size_t m = (size_t)2 * np;
    int p;
    for (p = 0; p < np; ++p) {
        phi[p] = -zeta[p];
        phi[np + p] = 0.0;
        phi[m + p] = 0.0;
        phi[m + np + p] = -zeta[p];
        phi[2 * m + p] = xs[p] * zeta[p];
        phi[2 * m + np + p] = ys[p] * zeta[p];
    }
    sf_sb_project_rotation_out(phi, 3, q1, np);
}

/* Solve the symmetric positive definite 3x3 system N x = b in place (Cholesky). */
int sf_sb_solve_spd3(const double N[9], double *b, int nrhs)
{
    double l00, l10, l20, l11, l21, l22;
    int j;
    if (!(N[0] > 0.0)) return 0;
    l00 = sqrt(N[0]);
    l10 = N[1] / l00;
    l20 = N[2] / l00;
    l11 = N[4] - l10 * l10;
    if (!(l11 > 1e-14 * N[4])) return 0;
    l11 = sqrt(l11);
    l21 = (N[5] - l20 * l10) / l11;
    l22 = N[8] - l20 * l20 - l21 * l21;
    if (!(l22 > 1e-14 * N[8])) return 0;
    l22 = sqrt(l22);
    for (j = 0; j < nrhs; ++j) {
        double *x = b + 3 * j;
        double y0 = x[0] / l00, y1 = (x[1] - l10 * y0) / l11, y2 = (x[2] - l20 * y0 - l21 * y1) / l22;
        x[2] = y2 / l22;
        x[1] = (y1 - l21 * x[2]) / l11;
        x[0] = (y0 - l10 * x[1] - l20 * x[2]) / l00;
    }
    return 1;
}

subsfm_status sf_sb_fit_translations(double *Tw, const double *zeta, const double *A, const double *q1,
                                     const double *xs, const double *ys, int np, int n, double *scratch)
{
    const size_t m = (size_t)2 * np;
    double *phi = scratch, N[9];
    int a, b, k;
    sf_sb_projected_phi(phi, zeta, q1, xs, ys, np);
    for (a = 0; a < 3; ++a)
        for (b = 0; b < 3; ++b) N[a + 3 * b] = sf_dot(phi + a * m, phi + b * m, m);
    for (k = 0; k < n; ++k)
        for (a = 0; a < 3; ++a) Tw[3 * k + a] = sf_dot(phi + a * m, A + (size_t)k * m, m);
    if (!sf_sb_solve_spd3(N, Tw, n)) return SUBSFM_ERR_RANK_DEFICIENT;
    return SUBSFM_OK;
}

double sf_sb_cost(const double *zeta, const double *Tw, const double *A, const double *q1,
                  const double *xs, const double *ys, int np, int n, double *scratch)
{
    const size_t m = (size_t)2 * np;
    double total = 0.0;
    int k, p;
    size_t r;
    /* per frame: f = Phi(zeta) t_k, its projection off Q1 (the dot products
     * with Q1 taken while f is formed, in the order of
     * sf_sb_project_rotation_out: the same bits), the squared residual */
    const double *qa = q1, *qb = q1 + m, *qc = q1 + 2 * m;
    for (k = 0; k < n; ++k) {
        const double *t = Tw + 3 * k, *ak = A + (size_t)k * m;
        double pa = 0.0, pb = 0.0, pc = 0.0;
        for (p = 0; p < np; ++p) {
            const double f = zeta[p] * (t[2] * xs[p] - t[0]);
            scratch[p] = f;
            pa += qa[p] * f;
            pb += qb[p] * f;
            pc += qc[p] * f;
        }
        for (p = 0; p < np; ++p) {
            const double f = zeta[p] * (t[2] * ys[p] - t[1]);
            scratch[np + p] = f;
            pa += qa[np + p] * f;
            pb += qb[np + p] * f;
            pc += qc[np + p] * f;
        }
        for (r = 0; r < m; ++r) {
            double d = ak[r] - (scratch[r] - (pa * qa[r] + pb * qb[r] + pc * qc[r]));
            total += d * d;
        }
    }
    return total;
}

/* ---- Gauss-Newton refit ------------------------------------------------------------------ */

int sf_sb_motion_nparams(int n, int mode, int r) { return mode == SF_SB_REFIT_FREE ? 3 * n : 3 * r + r * n; }

static int refit_nparams(int np, int n, int mode, int r)
{
    return mode == SF_SB_REFIT_FREE ? np + 3 * n : np + 3 * r + r * n;
}

/* Every refit takes the structured step below (no np x np matrix): FREE, BASIS
 * with r = 1 (linear motion) and r = 2 (the planar methods). The dense normal
 * equations it replaced are the test reference (dense_refit_step in
 * tests/c/test_smallbase_scale.c: one step equal to rounding). */

subsfm_status sf_sb_refit_scratch(int np, int n, int mode, int r, size_t *doubles)
{
    size_t q, total;
    int ov = 0;
    if ((mode != SF_SB_REFIT_FREE && mode != SF_SB_REFIT_BASIS) || r < 1 || r > 3)
        return SUBSFM_ERR_INTERNAL;
    q = (size_t)refit_nparams(np, n, mode, r);
    /* the structured step's work, then delta, theta, theta' (q), residual (2np), Tw' (3n) */
    total = sf_size_add(sf_sb_sg_doubles(np, n, mode, r, &ov), 3 * q + 2 * (size_t)np + 3 * (size_t)n, &ov);
    if (ov) return SUBSFM_ERR_SIZE_OVERFLOW;
    *doubles = total;
    return SUBSFM_OK;
}

static void basis_to_tw(double *Tw, const double *V, const double *M, int r, int n)
{
    int k, a, b;
    for (k = 0; k < n; ++k)
        for (a = 0; a < 3; ++a) {
            double s = 0.0;
            for (b = 0; b < r; ++b) s += V[3 * b + a] * M[r * k + b];
            Tw[3 * k + a] = s;
        }
}

/* Tw of a parameter vector theta = [zeta | V | M]. */
static void theta_to_tw(double *Tw, const double *theta, int np, int n, int mode, int r)
{
    if (mode == SF_SB_REFIT_FREE)
        memcpy(Tw, theta + np, sizeof(double) * 3 * (size_t)n);
    else
        basis_to_tw(Tw, theta + np, theta + np + 3 * r, r, n);
}

/* The local Jacobian dt_k / d theta (3 x qk, column-major) and the global
 * indices of its columns. Returns qk. */
int sf_sb_motion_jacobian(double *Dt, int *idx, const double *theta, int k, int np, int mode, int r)
{
    int a, b;
    if (mode == SF_SB_REFIT_FREE) {
        memset(Dt, 0, sizeof(double) * 9);
        for (a = 0; a < 3; ++a) { Dt[a + 3 * a] = 1.0; idx[a] = np + 3 * k + a; }
        return 3;
    } else {
        const double *V = theta + np, *Mk = theta + np + 3 * r + r * k;
        int qk = 4 * r;
        memset(Dt, 0, sizeof(double) * 3 * (size_t)qk);
        for (b = 0; b < r; ++b)
            for (a = 0; a < 3; ++a) {
                Dt[a + 3 * (3 * b + a)] = Mk[b]; /* d(V m_k)/dV_ab = m_kb e_a */
                idx[3 * b + a] = np + 3 * b + a;
            }
        for (b = 0; b < r; ++b) {
            for (a = 0; a < 3; ++a) Dt[a + 3 * (3 * r + b)] = V[3 * b + a];
            idx[3 * r + b] = np + 3 * r + r * k + b;
        }
        return qk;
    }
}

static subsfm_status refit_run(double *zeta, double *V, double *M, double *Tw, double *cost, int mode, int r,
                               int steps, double floor_ratio, const double *A, const double *q1,
                               const double *xs, const double *ys, int np, int n, double *scratch,
                               size_t scratch_doubles)
{
    const int q = refit_nparams(np, n, mode, r);
    size_t need = 0;
    double *delta, *theta, *theta_n, *f, *Tn;
    double lambda = 0.0, F, floor = 0.0;
    sg_system sys;
    int step, i, ov = 0; /* sf_sb_refit_scratch has checked the sizes */
    subsfm_status st = sf_sb_refit_scratch(np, n, mode, r, &need);
    if (st != SUBSFM_OK) return st;
    if (scratch_doubles < need) return SUBSFM_ERR_INTERNAL;
    if (floor_ratio > 0.0) {
        if (mode != SF_SB_REFIT_BASIS) return SUBSFM_ERR_INTERNAL;
        for (i = 0; i < np; ++i) floor += zeta[i];
        floor *= floor_ratio / np;
        if (!(floor > 0.0) || !isfinite(floor)) return SUBSFM_ERR_DEGENERATE;
    }
    memset(&sys, 0, sizeof sys);
    sf_sb_sg_layout(&sys, scratch, sf_sb_sg_doubles(np, n, mode, r, &ov), np, n, mode, r);
    delta = scratch + sf_sb_sg_doubles(np, n, mode, r, &ov);
    theta = delta + q;
    theta_n = theta + q;
    f = theta_n + q;
    Tn = f + 2 * (size_t)np;

    memcpy(theta, zeta, sizeof(double) * np);
    for (i = 0; i < np && floor > 0.0; ++i) /* a start below the bound: projected onto it */
        if (!(theta[i] >= floor)) theta[i] = floor;
    if (mode == SF_SB_REFIT_FREE) {
        memcpy(theta + np, M, sizeof(double) * 3 * (size_t)n);
    } else {
        memcpy(theta + np, V, sizeof(double) * 3 * (size_t)r);
        memcpy(theta + np + 3 * r, M, sizeof(double) * (size_t)r * n);
    }
    theta_to_tw(Tw, theta, np, n, mode, r);
    F = sf_sb_cost(theta, Tw, A, q1, xs, ys, np, n, f);
    if (!isfinite(F)) return SUBSFM_ERR_NO_CONVERGENCE;

    for (step = 0; step < steps && F > 0.0; ++step) {
        double Fprev = F;
        int tries, accepted = 0;
        st = sf_sb_sg_assemble(&sys, theta, Tw, r, A, q1, xs, ys);
        if (st != SUBSFM_OK) return st;
        for (tries = 0; tries < 7 && !accepted; ++tries) {
            double Fn;
            st = sf_sb_sg_solve(&sys, delta, lambda);
            if (st == SUBSFM_ERR_RANK_DEFICIENT) { lambda = lambda > 0.0 ? lambda * 10.0 : 1e-6; continue; }
            if (st != SUBSFM_OK) return st;
            for (i = 0; i < q; ++i) theta_n[i] = theta[i] + delta[i];
            for (i = 0; i < np && floor > 0.0; ++i) /* the projection onto the bound */
                if (!(theta_n[i] >= floor)) theta_n[i] = floor;
            theta_to_tw(Tn, theta_n, np, n, mode, r);
            Fn = sf_sb_cost(theta_n, Tn, A, q1, xs, ys, np, n, f);
            if (Fn < F) { /* the safeguard: keep a step only when it lowers the cost */
                memcpy(theta, theta_n, sizeof(double) * q);
                memcpy(Tw, Tn, sizeof(double) * 3 * (size_t)n);
                F = Fn;
                accepted = 1;
                lambda = lambda > 1e-9 ? lambda * 0.1 : 0.0;
            } else {
                lambda = lambda > 0.0 ? lambda * 10.0 : 1e-6;
            }
        }
        if (!accepted || Fprev - F <= 1e-9 * Fprev) break; /* the next step would gain < 1e-18 */
    }
    memcpy(zeta, theta, sizeof(double) * np);
    if (mode == SF_SB_REFIT_FREE) {
        memcpy(M, theta + np, sizeof(double) * 3 * (size_t)n);
    } else {
        memcpy(V, theta + np, sizeof(double) * 3 * (size_t)r);
        memcpy(M, theta + np + 3 * r, sizeof(double) * (size_t)r * n);
    }
    *cost = F;
    return SUBSFM_OK;
}

subsfm_status sf_sb_refit(double *zeta, double *V, double *M, double *Tw, double *cost, int mode, int r,
                          int steps, const double *A, const double *q1, const double *xs,
                          const double *ys, int np, int n, double *scratch, size_t scratch_doubles)
{
    return refit_run(zeta, V, M, Tw, cost, mode, r, steps, 0.0, A, q1, xs, ys, np, n, scratch,
                     scratch_doubles);
}

subsfm_status sf_sb_refit_floor(double *zeta, double *V, double *M, double *Tw, double *cost, int r,
                                int steps, double floor_ratio, const double *A, const double *q1,
                                const double *xs, const double *ys, int np, int n, double *scratch,
                                size_t scratch_doubles)
{
    if (!(floor_ratio > 0.0 && floor_ratio < 1.0)) return SUBSFM_ERR_INTERNAL;
    return refit_run(zeta, V, M, Tw, cost, SF_SB_REFIT_BASIS, r, steps, floor_ratio, A, q1, xs, ys, np, n,
                     scratch, scratch_doubles);
}

subsfm_status sf_sb_normalise_scale(double *zeta, double *Tw, int np, int n)
{
    double mean = 0.0;
    int p, k;
    for (p = 0; p < np; ++p) mean += zeta[p];
    mean /= np;
    if (!(mean > 0.0) || !isfinite(mean)) return SUBSFM_ERR_DEGENERATE;
    for (p = 0; p < np; ++p) zeta[p] /= mean;
    for (k = 0; k < 3 * n; ++k) Tw[k] *= mean;
    return SUBSFM_OK;
}

double sf_sb_change(const double *Ra, const double *Rb, const double *Ta, const double *Tb,
                    const double *za, const double *zb, int np, int nf)
{
    double worst = 0.0, dt = 0.0, nt = 0.0, dz = 0.0, nz = 0.0;
    int i, k, p;
    for (i = 1; i < nf; ++i) {
        double Rd[9], ang;
        sf_mat3_mul_a_bt(Rd, Ra + 9 * i, Rb + 9 * i);
        ang = sf_rotation_angle(Rd);
        if (!(ang <= worst)) worst = ang;
    }
    for (k = 0; k < 3 * (nf - 1); ++k) {
        dt += (Ta[k] - Tb[k]) * (Ta[k] - Tb[k]);
        nt += Tb[k] * Tb[k];
    }
    for (p = 0; p < np; ++p) {
        dz += (za[p] - zb[p]) * (za[p] - zb[p]);
        nz += zb[p] * zb[p];
    }
    if (nt > 0.0 && !(sqrt(dt / nt) <= worst)) worst = sqrt(dt / nt);
    if (nz > 0.0 && !(sqrt(dz / nz) <= worst)) worst = sqrt(dz / nz);
    return worst;
}

double sf_sb_reprojection_rms(const double *x, int np, int nf, const double *R, const double *T,
                              const double *zeta)
{
    double sum = 0.0;
    int i, p, a;
    if (nf < 2) return 0.0;
    for (i = 1; i < nf; ++i) {
        const double *xi = x + (size_t)i * np * 2, *Ti = T + 3 * (i - 1);
        for (p = 0; p < np; ++p) {
            double v[3] = { x[2 * p], x[2 * p + 1], 1.0 }, w[3];
            for (a = 0; a < 3; ++a) v[a] -= Ti[a] * zeta[p];
            sf_mat3_apply(w, R + 9 * i, v);
            if (!(w[2] > 0.0)) { sum += 1e6; continue; }
            {
                double ex = w[0] / w[2] - xi[2 * p], ey = w[1] / w[2] - xi[2 * p + 1];
                sum += ex * ex + ey * ey;
            }
        }
    }
    return sqrt(sum / ((double)(nf - 1) * np));
}
