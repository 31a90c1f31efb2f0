/* sb_wide.c - the wide-baseline start of the default solve (issue 11, "several
 * starts"): a candidate that does not rest on the small-baseline approximation.
 *
 *   1. the widest pair (0, j): the frame whose rays, de-rotated by the
 *      rotation-only fit, move farthest from frame 0's (the median over the
 *      tracks of || x_p^j - pi(R^j x_p^0) ||^2: the parallax, tau's image);
 *   2. the essential matrix of (0, j) by the linear eight-point algorithm on
 *      Hartley-normalised coordinates (R. Hartley, "In defense of the
 *      eight-point algorithm", PAMI 1997): u_j^T E u_0 = 0 with
 *      u = (x, y, 1), E = [t]_x R for u_j ~ R u_0 + t; E projected onto the
 *      essential manifold (singular values 1, 1, 0);
 *   3. the four poses (R, t) = (U W V^T or U W^T V^T, +-u_3) of that
 *      decomposition (Hartley and Zisserman, "Multiple View Geometry", 9.6.2),
 *      the one with the most points in front of both cameras (cheirality);
 *   4. every point triangulated from the pair in closed form: z u_j ~ R z0 u_0 + t
 *      gives z0 = -(u_j x t).(u_j x R u_0) / |u_j x R u_0|^2 (the least-squares
 *      depth along ray 0); a point with no parallax or behind a camera goes to
 *      the far depth along its ray (PAIR_FAR_DEPTH median depths);
 *   5. every other frame resected from those points by the linear DLT of
 *      P = [A | b] ~ [R | t] (12 unknowns, two equations a point: the smallest
 *      eigenvector of the 12 x 12 normal matrix on centred and scaled points),
 *      R the rotation nearest to A / scale, the sign that puts the points in
 *      front;
 *   6. in the library's convention: T^i = -R^i^T t^i (camera i sees
 *      R^i (X - T^i)), |T^j| = 1.
 * The answer is exact on noise-free data with enough points (8 for the pair,
 * 6 for each resection, in general position); the pipeline refines it as it
 * refines the small-baseline starts and judges it by the same criterion. */
#include "smallbase/sb_select.h"
#include "smallbase/sb_internal.h"
#include "core/linalg.h"
#include <math.h>
#include <string.h>

#define PAIR_FAR_DEPTH 100.0    /* far points at this many median depths */
#define PAIR_MIN_POINTS 8       /* the eight-point algorithm */
#define RESECT_MIN_POINTS 6     /* the DLT of [R | t] */
#define PAIR_NULL_GAP 1e-10     /* a second null vector: below this share of the largest eigenvalue */

static double sq(double v) { return v * v; }

size_t sf_sb_wide_scratch_doubles(int np)
{
    size_t lwork = 0;
    if (sf_sym_eig_lwork('V', 12, &lwork) != SUBSFM_OK) lwork = 0;
    return 144 + lwork + 2 * (size_t)(np > 0 ? np : 0);
}

/* The frame j >= 1 of largest median parallax against frame 0 under the
 * rotations R (nf x 9; R^0 = I). scratch: np doubles. */
static int widest_frame(const double *x, int nf, int np, const double *R, double *scratch)
{
    double best = -1.0;
    int i, p, j = nf - 1;
    for (i = 1; i < nf; ++i) {
        const double *xi = x + (size_t)i * np * 2, *Ri = R + 9 * i;
        double med;
        for (p = 0; p < np; ++p) {
            double u[3] = { x[2 * p], x[2 * p + 1], 1.0 }, y[3];
            sf_mat3_apply(y, Ri, u);
            scratch[p] = y[2] > 0.0 ? sq(y[0] / y[2] - xi[2 * p]) + sq(y[1] / y[2] - xi[2 * p + 1])
                                    : INFINITY;
        }
        med = sf_sb_kth_smallest(scratch, (size_t)np, (size_t)np / 2);
        if (med > best) { best = med; j = i; }
    }
    return j;
}

/* Hartley's normalisation of frame i's points: h = (s, cx, cy), the
 * normalised point s (x - cx, y - cy) at mean distance sqrt(2). */
static int hartley(double h[3], const double *xi, int np)
{
    double cx = 0.0, cy = 0.0, d = 0.0;
    int p;
    for (p = 0; p < np; ++p) { cx += xi[2 * p]; cy += xi[2 * p + 1]; }
    cx /= np; cy /= np;
    for (p = 0; p < np; ++p) d += sqrt(sq(xi[2 * p] - cx) + sq(xi[2 * p + 1] - cy));
    d /= np;
    if (!(d > 0.0)) return 0;
    h[0] = sqrt(2.0) / d; h[1] = cx; h[2] = cy;
    return 1;
}

/* The eigenvector of the smallest eigenvalue of the n x n symmetric A
 * (destroyed) into v. scratch: lwork doubles. SUBSFM_ERR_DEGENERATE when the
 * second-smallest eigenvalue is below PAIR_NULL_GAP times the largest: the
 * null space is not one line (e.g. points on a 3-D line, or a plane seen
 * without parallax: the constraints do not fix the matrix). */
static subsfm_status smallest_eigenvector(double *v, double *A, int n, double *work, size_t lwork)
{
    double w[12];
    subsfm_status st = sf_sym_eig('V', n, A, n, w, work, lwork);
    if (st != SUBSFM_OK) return st;
    if (!(w[1] > PAIR_NULL_GAP * w[n - 1])) return SUBSFM_ERR_DEGENERATE;
    memcpy(v, A, sizeof(double) * (size_t)n);   /* column 0: ascending order */
    return SUBSFM_OK;
}

/* Step 2: E (row-major) with u_j^T E u_0 = 0 by eight points on normalised
 * coordinates, E = N_j^T F N_0 with N = [[s, 0, -s cx], [0, s, -s cy], [0, 0, 1]]. */
static subsfm_status eight_point(double E[9], const double *x0, const double *xj, int np,
                                 double *M, double *work, size_t lwork)
{
    double h0[3], hj[3], f[9], N0[9], Nj[9], FN[9];
    int p, a, b;
    subsfm_status st;
    if (!hartley(h0, x0, np) || !hartley(hj, xj, np)) return SUBSFM_ERR_DEGENERATE;
    memset(M, 0, sizeof(double) * 81);
    for (p = 0; p < np; ++p) {
        double u0 = h0[0] * (x0[2 * p] - h0[1]), v0 = h0[0] * (x0[2 * p + 1] - h0[2]);
        double uj = hj[0] * (xj[2 * p] - hj[1]), vj = hj[0] * (xj[2 * p + 1] - hj[2]);
        double r[9] = { uj * u0, uj * v0, uj, vj * u0, vj * v0, vj, u0, v0, 1.0 };
        for (a = 0; a < 9; ++a)
            for (b = 0; b <= a; ++b) M[a * 9 + b] += r[a] * r[b];
    }
    for (a = 0; a < 9; ++a)
        for (b = a + 1; b < 9; ++b) M[a * 9 + b] = M[b * 9 + a];
    st = smallest_eigenvector(f, M, 9, work, lwork);
    if (st != SUBSFM_OK) return st;
    memset(N0, 0, sizeof N0);
    memset(Nj, 0, sizeof Nj);
    N0[0] = N0[4] = h0[0]; N0[2] = -h0[0] * h0[1]; N0[5] = -h0[0] * h0[2]; N0[8] = 1.0;
    Nj[0] = Nj[4] = hj[0]; Nj[2] = -hj[0] * hj[1]; Nj[5] = -hj[0] * hj[2]; Nj[8] = 1.0;
    sf_mat3_mul(FN, f, N0);
    sf_mat3_mul_at_b(E, Nj, FN);
    return sf_all_finite(E, 9) ? SUBSFM_OK : SUBSFM_ERR_DEGENERATE;
}

/* Step 3's ingredients: E = U diag(s1, s2, s3) V^T with det U = det V = +1,
 * from the eigenvectors of E^T E (V) and U's first two columns E v_k / s_k,
 * u_3 = u_1 x u_2. U and V row-major, columns the singular vectors. */
static subsfm_status essential_factors(double U[9], double V[9], const double E[9])
{
    double G[9], w[3], work[128], u[3][3], v[3][3];
    size_t lwork = 0;
    subsfm_status st;
    int k, a;
    sf_mat3_mul_at_b(G, E, E);
    st = sf_sym_eig_lwork('V', 3, &lwork);
    if (st != SUBSFM_OK || lwork > sizeof work / sizeof work[0]) return SUBSFM_ERR_INTERNAL;
    st = sf_sym_eig('V', 3, G, 3, w, work, lwork);
    if (st != SUBSFM_OK) return st;
    for (k = 0; k < 3; ++k)              /* descending: v[0] the largest */
        for (a = 0; a < 3; ++a) v[k][a] = G[(2 - k) * 3 + a];
    sf_cross3(v[2], v[0], v[1]);
    for (k = 0; k < 2; ++k) {
        double n;
        sf_mat3_apply(u[k], E, v[k]);
        n = sf_norm3(u[k]);
        if (!(n > 0.0)) return SUBSFM_ERR_DEGENERATE;
        for (a = 0; a < 3; ++a) u[k][a] /= n;
    }
    sf_cross3(u[2], u[0], u[1]);
    for (k = 0; k < 3; ++k)
        for (a = 0; a < 3; ++a) { U[a * 3 + k] = u[k][a]; V[a * 3 + k] = v[k][a]; }
    return SUBSFM_OK;
}

/* Step 4: depths (z0 along ray 0, z1 in camera j) of track p under
 * u_j ~ R u_0 + t; 0 when the rays are parallel. */
static int triangulate_pair(double *z0, double *z1, const double u0[3], const double uj[3],
                            const double R[9], const double t[3])
{
    double Ru[3], a[3], b[3], den;
    sf_mat3_apply(Ru, R, u0);
    sf_cross3(a, uj, Ru);
    sf_cross3(b, uj, t);
    den = sf_dot3(a, a);
    if (!(den > 1e-24)) return 0;
    *z0 = -sf_dot3(b, a) / den;
    *z1 = *z0 * Ru[2] + t[2];
    return 1;
}

static void ray(double u[3], const double *xi, int p)
{
    u[0] = xi[2 * p]; u[1] = xi[2 * p + 1]; u[2] = 1.0;
}

/* Points in front of both cameras under the pose (R, t). */
static int points_in_front(const double *x0, const double *xj, int np, const double R[9],
                           const double t[3])
{
    int p, count = 0;
    for (p = 0; p < np; ++p) {
        double u0[3], uj[3], z0, z1;
        ray(u0, x0, p);
        ray(uj, xj, p);
        if (triangulate_pair(&z0, &z1, u0, uj, R, t) && z0 > 0.0 && z1 > 0.0) ++count;
    }
    return count;
}

/* Step 3: the pose of the pair with the most points in front. */
static subsfm_status pair_pose(double R[9], double t[3], const double E[9], const double *x0,
                               const double *xj, int np)
{
    static const double W[9] = { 0, -1, 0, 1, 0, 0, 0, 0, 1 };
    double U[9], V[9], UW[9], best = -1;
    subsfm_status st = essential_factors(U, V, E);
    int k;
    if (st != SUBSFM_OK) return st;
    for (k = 0; k < 4; ++k) {
        double Rk[9], tk[3], Wk[9];
        int a, count;
        for (a = 0; a < 9; ++a) Wk[a] = k < 2 ? W[a] : W[(a % 3) * 3 + a / 3];   /* W or W^T */
        sf_mat3_mul(UW, U, Wk);
        sf_mat3_mul_a_bt(Rk, UW, V);
        for (a = 0; a < 3; ++a) tk[a] = (k % 2 ? -1.0 : 1.0) * U[a * 3 + 2];
        count = points_in_front(x0, xj, np, Rk, tk);
        if (count > best) {
            best = count;
            memcpy(R, Rk, sizeof Rk);
            memcpy(t, tk, sizeof tk);
        }
    }
    return best >= PAIR_MIN_POINTS ? SUBSFM_OK : SUBSFM_ERR_POINT_AT_INFINITY;
}

/* Step 4 for every track; good[p] = 1 for a point in front of both with
 * parallax, the others at the far depth. depths: np doubles of scratch.
 * Returns the number of good points. */
static int pair_structure(double *X, double *good, double *far_out, const double *x0,
                          const double *xj, int np, const double R[9], const double t[3],
                          double *depths)
{
    double far;
    int p, n = 0;
    for (p = 0; p < np; ++p) {
        double u0[3], uj[3], z0 = 0.0, z1 = 0.0;
        ray(u0, x0, p);
        ray(uj, xj, p);
        good[p] = triangulate_pair(&z0, &z1, u0, uj, R, t) && z0 > 0.0 && z1 > 0.0 && isfinite(z0);
        X[3 * p] = z0 * u0[0]; X[3 * p + 1] = z0 * u0[1]; X[3 * p + 2] = z0;
        if (good[p] != 0.0) depths[n++] = z0;
    }
    if (n < RESECT_MIN_POINTS) return n;
    far = PAIR_FAR_DEPTH * sf_sb_kth_smallest(depths, (size_t)n, (size_t)n / 2);
    *far_out = far;
    for (p = 0; p < np; ++p)
        if (good[p] == 0.0 || X[3 * p + 2] > far) {
            double u0[3];
            ray(u0, x0, p);
            X[3 * p] = far * u0[0]; X[3 * p + 1] = far * u0[1]; X[3 * p + 2] = far;
            good[p] = 0.0;
        }
    return n;
}

/* Step 5: [R | t] of frame i from the good points (camera i: R X + t). */
static subsfm_status resect(double R[9], double t[3], const double *xi, const double *X,
                            const double *good, int np, double *M, double *work, size_t lwork)
{
    double c[3] = { 0, 0, 0 }, s = 0.0, P[12], A[9], b[3], scale, front = 0.0;
    int p, a, k, n = 0;
    subsfm_status st;
    for (p = 0; p < np; ++p)
        if (good[p] != 0.0) { for (a = 0; a < 3; ++a) c[a] += X[3 * p + a]; ++n; }
    if (n < RESECT_MIN_POINTS) return SUBSFM_ERR_DEGENERATE;
    for (a = 0; a < 3; ++a) c[a] /= n;
    for (p = 0; p < np; ++p)
        if (good[p] != 0.0) s += sqrt(sq(X[3 * p] - c[0]) + sq(X[3 * p + 1] - c[1]) + sq(X[3 * p + 2] - c[2]));
    s = s / n;
    if (!(s > 0.0)) return SUBSFM_ERR_DEGENERATE;
    memset(M, 0, sizeof(double) * 144);
    for (p = 0; p < np; ++p) {   /* rows u (p3 . X') - p1 . X' and v (p3 . X') - p2 . X' */
        double Xs[4], r[2][12];
        if (good[p] == 0.0) continue;
        for (a = 0; a < 3; ++a) Xs[a] = (X[3 * p + a] - c[a]) / s;
        Xs[3] = 1.0;
        for (a = 0; a < 4; ++a) {
            r[0][a] = -Xs[a]; r[0][4 + a] = 0.0; r[0][8 + a] = xi[2 * p] * Xs[a];
            r[1][a] = 0.0; r[1][4 + a] = -Xs[a]; r[1][8 + a] = xi[2 * p + 1] * Xs[a];
        }
        for (k = 0; k < 2; ++k)
            for (a = 0; a < 12; ++a) {
                int q;
                for (q = 0; q <= a; ++q) M[a * 12 + q] += r[k][a] * r[k][q];
            }
    }
    for (a = 0; a < 12; ++a)
        for (k = a + 1; k < 12; ++k) M[a * 12 + k] = M[k * 12 + a];
    st = smallest_eigenvector(P, M, 12, work, lwork);
    if (st != SUBSFM_OK) return st;
    for (p = 0; p < np; ++p)     /* the sign that puts the points in front */
        if (good[p] != 0.0) {
            double z = P[11];
            for (a = 0; a < 3; ++a) z += P[8 + a] * (X[3 * p + a] - c[a]) / s;
            front += z > 0.0 ? 1.0 : -1.0;
        }
    if (front < 0.0)
        for (a = 0; a < 12; ++a) P[a] = -P[a];
    for (a = 0; a < 3; ++a) {
        for (k = 0; k < 3; ++k) A[a * 3 + k] = P[4 * a + k];
        b[a] = P[4 * a + 3];
    }
    st = sf_nearest_rotation(R, A);
    if (st != SUBSFM_OK) return st;
    /* P' X' = lambda (R X + t) with X' = (X - c) / s: A = lambda s R (least
     * squares: lambda s = tr(R^T A) / 3), b = lambda (R c + t) */
    scale = 0.0;
    for (a = 0; a < 9; ++a) scale += R[a] * A[a];
    scale /= 3.0;
    if (!(scale > 0.0)) return SUBSFM_ERR_DEGENERATE;
    {
        double Rc[3];
        sf_mat3_apply(Rc, R, c);
        for (a = 0; a < 3; ++a) t[a] = b[a] * s / scale - Rc[a];
    }
    return sf_all_finite(t, 3) ? SUBSFM_OK : SUBSFM_ERR_DEGENERATE;
}

/* Points behind a resected camera (noise at little parallax) to the far
 * depth along their ray; returns 0 when one stays behind. */
static int points_to_front(double *X, double *good, const double *R, const double *T, int nf,
                           int np, const double *x0, double far)
{
    int i, p;
    for (p = 0; p < np; ++p)
        for (i = 1; i < nf; ++i) {
            const double *Ti = T + 3 * i;
            double d[3] = { X[3 * p] - Ti[0], X[3 * p + 1] - Ti[1], X[3 * p + 2] - Ti[2] }, y[3];
            sf_mat3_apply(y, R + 9 * i, d);
            if (y[2] > 0.0) continue;
            if (good[p] == 0.0) return 0;
            X[3 * p] = far * x0[2 * p]; X[3 * p + 1] = far * x0[2 * p + 1]; X[3 * p + 2] = far;
            good[p] = 0.0;
            i = 0;   /* check the far point in every frame */
        }
    return 1;
}

static void centre_of(double T[3], const double R[9], const double t[3])
{
    sf_mat3_apply_t(T, R, t);
    T[0] = -T[0]; T[1] = -T[1]; T[2] = -T[2];
}

subsfm_status sf_sb_wide_candidate(sf_sb_candidate *c, const double *x, int nf, int np,
                                   const double *R_rotation, double *scratch)
{
    double *M = scratch, *good, *work, *depths, E[9], R[9], t[3], far;
    size_t lwork = 0;
    const double *x0 = x, *xj;
    subsfm_status st;
    int i, j;
    c->motion = SUBSFM_MOTION_GENERAL;
    c->method = SUBSFM_SB_METHOD_AUTO;
    c->converged = 1;
    c->cost = INFINITY;
    c->status = SUBSFM_ERR_NO_CONVERGENCE;
    memset(c->normal, 0, sizeof c->normal);
    if (nf < 2 || np < PAIR_MIN_POINTS) return c->status = SUBSFM_ERR_BAD_SIZE;
    st = sf_sym_eig_lwork('V', 12, &lwork);
    if (st != SUBSFM_OK) return c->status = st;
    work = M + 144;
    good = work + lwork;
    depths = good + np;
    j = R_rotation != NULL ? widest_frame(x, nf, np, R_rotation, depths) : nf - 1;
    xj = x + (size_t)j * np * 2;
    st = eight_point(E, x0, xj, np, M, work, lwork);
    if (st == SUBSFM_OK) st = pair_pose(R, t, E, x0, xj, np);
    if (st != SUBSFM_OK) return c->status = st;
    sf_mat3_identity(c->R);
    memset(c->T, 0, 3 * sizeof(double));
    memcpy(c->R + 9 * j, R, sizeof R);
    centre_of(c->T + 3 * j, R, t);
    if (pair_structure(c->X, good, &far, x0, xj, np, R, t, depths) < RESECT_MIN_POINTS)
        return c->status = SUBSFM_ERR_POINT_AT_INFINITY;
    for (i = 1; i < nf; ++i) {
        if (i == j) continue;
        st = resect(c->R + 9 * i, t, x + (size_t)i * np * 2, c->X, good, np, M, work, lwork);
        if (st != SUBSFM_OK) return c->status = st;
        centre_of(c->T + 3 * i, c->R + 9 * i, t);
    }
    if (!points_to_front(c->X, good, c->R, c->T, nf, np, x0, far))
        return c->status = SUBSFM_ERR_POINT_AT_INFINITY;
    c->cost = sf_sb_track_costs(depths, x, nf, np, c->R, c->T, c->X);
    c->status = isfinite(c->cost) ? SUBSFM_OK : SUBSFM_ERR_POINT_AT_INFINITY;
    return c->status;
}
