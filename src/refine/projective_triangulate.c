/* projective_triangulate.c - the point of one track that minimises its
 * re-projection error with the cameras fixed (issue 13: a refinement of
 * cameras and points lands in bad basins per track; with the cameras fixed
 * each track is a small problem that can be solved globally or from many
 * starts).
 *
 * Two views: Hartley and Sturm, "Triangulation", Computer Vision and Image
 * Understanding 68(2), 1997, section 5 (also Hartley and Zisserman, Multiple
 * View Geometry, 2nd ed., algorithm 12.1): the optimal corrected pair
 * (x^, x'^) satisfies x'^T F x^ = 0 and minimises d(x, x^)^2 + d(x', x'^)^2;
 * with both observations moved to the origin and both epipoles rotated onto
 * the x axis, e = (1, 0, f), e' = (1, 0, f'), F has the form
 *     F = [ f f' d   -f' c   -f' d ]
 *         [ -f b       a       b   ]
 *         [ -f d       c       d   ]                                     (HS 5)
 * the epipolar lines through the origin's neighbourhood are parameterised by
 * one t, l(t) = (t f, 1, -t), l'(t) = (-f' (c t + d), a t + b, c t + d), and
 * the cost is
 *     s(t) = t^2 / (1 + f^2 t^2) + (c t + d)^2 / ((a t + b)^2 + f'^2 (c t + d)^2)
 * whose stationary points are the real roots of the degree-6 polynomial
 *     g(t) = t ((a t + b)^2 + f'^2 (c t + d)^2)^2
 *            - (a d - b c) (1 + f^2 t^2)^2 (a t + b) (c t + d);            (HS 6)
 * the global minimum is the least s over those roots and t = infinity. This
 * holds for any two projective cameras: only F, the pixel distances and the
 * exact intersection of the corrected rays enter.
 *
 * n views: no closed form; the cost has a few local minima. Starts: the given
 * point (if any), the linear (DLT) point of all views, and the two-view
 * optimum of pairs of views (all pairs up to TRI_MAX_PAIR_STARTS, else the
 * neighbouring and the opposite pairs), each polished by Levenberg-Marquardt
 * on the track's own cost over all its views; the least cost wins. */
#include "projective.h"
#include "projective/proj.h"
#include "core/linalg.h"
#include <math.h>

#define TRI_LM_ITERATIONS 50
#define TRI_MAX_PAIR_STARTS 45

/* A projection this close to its line at infinity is not admissible (as the refinement's). */
static int tri_at_infinity(const double y[3], const double *P, const double *X)
{
    return !(fabs(y[2]) > 1e-14 * sf_norm(P, 12) * sf_norm(X, 4));
}

static void tri_project(double y[3], const double *P, const double *X)
{
    int r;
    for (r = 0; r < 3; ++r) y[r] = P[4 * r] * X[0] + P[4 * r + 1] * X[1] + P[4 * r + 2] * X[2] + P[4 * r + 3] * X[3];
}

/* Sum of squared re-projection errors of X in the k views (P[k][12],
 * uv[k][2]); INFINITY when a projection is at infinity. */
static double track_cost(const double *P, const double *uv, int k, const double X[4])
{
    double c = 0.0;
    int i;
    for (i = 0; i < k; ++i) {
        double y[3], ex, ey;
        tri_project(y, P + 12 * (size_t)i, X);
        if (tri_at_infinity(y, P + 12 * (size_t)i, X)) return INFINITY;
        ex = y[0] / y[2] - uv[2 * i];
        ey = y[1] / y[2] - uv[2 * i + 1];
        c += ex * ex + ey * ey;
    }
    return c;
}

/* B (4 x 3, row-major): an orthonormal basis of the complement of the unit
 * X, the columns but one of the Householder reflector taking X to its
 * largest axis. */
static void point_tangent_basis(double B[12], const double X[4])
{
    double h[4], hh = 0.0;
    int k = 0, r, c, col;
    for (r = 1; r < 4; ++r)
        if (fabs(X[r]) > fabs(X[k])) k = r;
    for (r = 0; r < 4; ++r) h[r] = X[r];
    h[k] += h[k] >= 0.0 ? 1.0 : -1.0;
    for (r = 0; r < 4; ++r) hh += h[r] * h[r];
    for (r = 0; r < 4; ++r)
        for (c = 0, col = 0; c < 4; ++c) {
            if (c == k) continue;
            B[3 * r + col++] = (r == c ? 1.0 : 0.0) - 2.0 * h[r] * h[c] / hh;
        }
}

/* Gauss-Newton normal equations of the track at the unit X in the tangent
 * coordinates: H (3 x 3, row-major) and g = J^T r. */
static void point_normal_equations(double H[9], double g[3], const double *P, const double *uv, int k,
                                   const double X[4], const double B[12])
{
    int i, a, b, q;
    for (a = 0; a < 9; ++a) H[a] = 0.0;
    for (a = 0; a < 3; ++a) g[a] = 0.0;
    for (i = 0; i < k; ++i) {
        const double *Pi = P + 12 * (size_t)i;
        double y[3], J[2][3];
        tri_project(y, Pi, X);
        for (a = 0; a < 2; ++a) {
            const double p = y[a] / y[2], r = p - uv[2 * i + a];
            for (q = 0; q < 3; ++q) {
                double s = 0.0;
                for (b = 0; b < 4; ++b) s += (Pi[4 * a + b] - p * Pi[8 + b]) * B[3 * b + q];
                J[a][q] = s / y[2];
            }
            for (q = 0; q < 3; ++q) g[q] += J[a][q] * r;
        }
        for (a = 0; a < 3; ++a)
            for (b = 0; b < 3; ++b) H[3 * a + b] += J[0][a] * J[0][b] + J[1][a] * J[1][b];
    }
}

/* Solves the 3 x 3 symmetric positive definite (H + mu diag H) d = -g by
 * Cholesky; 0 when the damped matrix is not positive definite. */
static int damped_step(double d[3], const double H[9], const double g[3], double mu)
{
    double L[9], y[3];
    int a, b, c;
    for (a = 0; a < 9; ++a) L[a] = H[a];
    for (a = 0; a < 3; ++a) L[4 * a] += mu * H[4 * a] + 1e-300;
    for (a = 0; a < 3; ++a) {
        for (b = 0; b <= a; ++b) {
            double s = L[3 * a + b];
            for (c = 0; c < b; ++c) s -= L[3 * a + c] * L[3 * b + c];
            if (a == b) {
                if (!(s > 0.0)) return 0;
                L[4 * a] = sqrt(s);
            } else {
                L[3 * a + b] = s / L[4 * b];
            }
        }
    }
    for (a = 0; a < 3; ++a) {
        double s = -g[a];
        for (c = 0; c < a; ++c) s -= L[3 * a + c] * y[c];
        y[a] = s / L[4 * a];
    }
    for (a = 2; a >= 0; --a) {
        double s = y[a];
        for (c = a + 1; c < 3; ++c) s -= L[3 * c + a] * d[c];
        d[a] = s / L[4 * a];
    }
    return 1;
}

static void normalise4(double X[4])
{
    const double l = sf_norm(X, 4);
    int a;
    for (a = 0; a < 4; ++a) X[a] /= l;
}

/* Levenberg-Marquardt on the track's cost over X (on the unit sphere, steps
 * in its tangent space, as the refinement's points); returns the final cost,
 * X updated (INFINITY and X unchanged when the start is not admissible). */
static double polish_point(double X[4], const double *P, const double *uv, int k)
{
    double cost, mu = 1e-3;
    int it;
    if (!(sf_norm(X, 4) > 0.0) || !sf_all_finite(X, 4)) return INFINITY;
    normalise4(X);
    cost = track_cost(P, uv, k, X);
    if (!(cost < INFINITY)) return INFINITY;
    for (it = 0; it < TRI_LM_ITERATIONS && cost > 0.0; ++it) {
        double B[12], H[9], g[3], d[3], Xn[4], cn = INFINITY;
        int a, tries;
        point_tangent_basis(B, X);
        point_normal_equations(H, g, P, uv, k, X, B);
        for (tries = 0; tries < 12; ++tries, mu *= 10.0) {
            if (!damped_step(d, H, g, mu)) continue;
            for (a = 0; a < 4; ++a) Xn[a] = X[a] + B[3 * a] * d[0] + B[3 * a + 1] * d[1] + B[3 * a + 2] * d[2];
            normalise4(Xn);
            cn = track_cost(P, uv, k, Xn);
            if (cn < cost) break;
        }
        if (!(cn < cost)) break;
        mu = mu > 1e-12 ? mu * 0.1 : mu;
        for (a = 0; a < 4; ++a) X[a] = Xn[a];
        if (cost - cn <= 1e-15 * cost) { cost = cn; break; }
        cost = cn;
    }
    return cost;
}

/* The linear (DLT) point of the k views: the smallest eigenvector of the
 * 4 x 4 normal matrix of the normalised rows u P_3 - P_1, v P_3 - P_2. */
static subsfm_status dlt_point(double X[4], const double *P, const double *uv, int k, double *work,
                               size_t lwork)
{
    double N[16] = { 0.0 }, w[4];
    int t, a;
    for (t = 0; t < k; ++t) sf_proj_dlt_add_view(N, P + 12 * (size_t)t, uv + 2 * (size_t)t);
    if (sf_sym_eig('V', 4, N, 4, w, work, lwork) != SUBSFM_OK) return SUBSFM_ERR_LAPACK;
    for (a = 0; a < 4; ++a) X[a] = N[a];
    return SUBSFM_OK;
}

/* ---- two views (Hartley and Sturm) ------------------------------------------ */

static double det3_rows(const double *r0, const double *r1, const double *r2)
{
    return r0[0] * (r1[1] * r2[2] - r1[2] * r2[1]) - r0[1] * (r1[0] * r2[2] - r1[2] * r2[0]) +
           r0[2] * (r1[0] * r2[1] - r1[1] * r2[0]);
}

/* det of the 4 x 4 matrix with rows a0, a1, b0, b1 (cofactors along a0). */
static double det4_rows(const double *a0, const double *a1, const double *b0, const double *b1)
{
    double d = 0.0, rows[3][3];
    int c, r, q, col;
    const double *rest[3] = { a1, b0, b1 };
    for (c = 0; c < 4; ++c) {
        for (r = 0; r < 3; ++r)
            for (q = 0, col = 0; q < 4; ++q)
                if (q != c) rows[r][col++] = rest[r][q];
        d += ((c & 1) ? -1.0 : 1.0) * a0[c] * det3_rows(rows[0], rows[1], rows[2]);
    }
    return d;
}

/* F (3 x 3, row-major) with xb^T F xa = 0 for the images xa = Pa X, xb = Pb X:
 * F_ji = (-1)^(i+j) det [Pa without row i; Pb without row j]
 * (Hartley and Zisserman, (17.3)). */
static void fundamental_of_cameras(double F[9], const double *Pa, const double *Pb)
{
    int i, j;
    for (i = 0; i < 3; ++i)
        for (j = 0; j < 3; ++j) {
            const int i1 = i == 0 ? 1 : 0, i2 = i == 2 ? 1 : 2, j1 = j == 0 ? 1 : 0, j2 = j == 2 ? 1 : 2;
            F[3 * j + i] = (((i + j) & 1) ? -1.0 : 1.0) *
                           det4_rows(Pa + 4 * i1, Pa + 4 * i2, Pb + 4 * j1, Pb + 4 * j2);
        }
}

/* p(t) = sum_k c[k] t^k of degree deg, and its derivative, by Horner. */
static double poly_eval(const double *c, int deg, double t, double *dp)
{
    double p = c[deg], d = 0.0;
    int k;
    for (k = deg - 1; k >= 0; --k) {
        d = d * t + p;
        p = p * t + c[k];
    }
    if (dp != NULL) *dp = d;
    return p;
}

/* The root of the polynomial c in [lo, hi], where it is monotone and changes
 * sign: Newton steps kept inside the bracket, else bisection. */
static double bracketed_root(const double *c, int deg, double lo, double hi)
{
    double flo = poly_eval(c, deg, lo, NULL), t = 0.5 * (lo + hi);
    int it;
    for (it = 0; it < 200; ++it) {
        double d, f = poly_eval(c, deg, t, &d), tn;
        if (f == 0.0) return t;
        if ((f < 0.0) == (flo < 0.0)) { lo = t; flo = f; } else { hi = t; }
        tn = d != 0.0 ? t - f / d : lo;
        if (!(tn > lo && tn < hi)) tn = 0.5 * (lo + hi);
        if (!(fabs(tn - t) > 1e-15 * fabs(t)) || !(hi - lo > 1e-15 * (fabs(lo) + fabs(hi)))) return tn;
        t = tn;
    }
    return t;
}

/* The real roots of the polynomial c[0..deg] (deg <= 6), ascending; returns
 * their count. Isolated through the derivatives: between consecutive real
 * roots of p^(k+1) the derivative p^(k) is monotone, so each such interval
 * (and the two outer ones, closed by Cauchy's bound 1 + max |c_i / c_deg|,
 * which by Gauss-Lucas holds every derivative's roots too) has at most one
 * root of p^(k), found by bracketed_root(). No recursion: k runs down. */
static int real_roots(double *roots, const double *c, int deg)
{
    double D[7][7], crit[8], bound = 0.0;
    int k, q, count = 0;
    while (deg > 0 && c[deg] == 0.0) --deg;
    if (deg < 1) return 0;
    for (q = 0; q < deg; ++q)
        if (fabs(c[q] / c[deg]) > bound) bound = fabs(c[q] / c[deg]);
    bound += 1.0;
    for (q = 0; q <= deg; ++q) D[0][q] = c[q];
    for (k = 1; k < deg; ++k)
        for (q = 0; q <= deg - k; ++q) D[k][q] = D[k - 1][q + 1] * (q + 1);
    /* p^(deg-1) is linear */
    crit[0] = -D[deg - 1][0] / D[deg - 1][1];
    count = 1;
    for (k = deg - 2; k >= 0; --k) {
        double ends[8], found[8];
        int ne = 0, nf = 0;
        ends[ne++] = -bound;
        for (q = 0; q < count; ++q)
            if (crit[q] > -bound && crit[q] < bound) ends[ne++] = crit[q];
        ends[ne++] = bound;
        for (q = 0; q + 1 < ne; ++q) {
            const double fa = poly_eval(D[k], deg - k, ends[q], NULL), fb = poly_eval(D[k], deg - k, ends[q + 1], NULL);
            if (fa == 0.0) {
                if (nf == 0 || found[nf - 1] != ends[q]) found[nf++] = ends[q];
            } else if ((fa < 0.0) != (fb < 0.0) && fb != 0.0) {
                found[nf++] = bracketed_root(D[k], deg - k, ends[q], ends[q + 1]);
            }
        }
        if (poly_eval(D[k], deg - k, ends[ne - 1], NULL) == 0.0) found[nf++] = ends[ne - 1];
        for (q = 0; q < nf; ++q) crit[q] = found[q];
        count = nf;
    }
    for (q = 0; q < count; ++q) roots[q] = crit[q];
    return count;
}

/* out = a * b for polynomials of degrees da, db (coefficients ascending). */
static void poly_mul(double *out, const double *a, int da, const double *b, int db)
{
    int i, j;
    for (i = 0; i <= da + db; ++i) out[i] = 0.0;
    for (i = 0; i <= da; ++i)
        for (j = 0; j <= db; ++j) out[i + j] += a[i] * b[j];
}

/* The unit null vector of the rank-2 F (right: F e = 0, transpose: F^T e = 0),
 * the largest cross product of two of its rows (columns). */
static void epipole(double e[3], const double F[9], int transpose)
{
    double r[3][3], best = -1.0;
    int a, b, q;
    for (a = 0; a < 3; ++a)
        for (q = 0; q < 3; ++q) r[a][q] = transpose ? F[3 * q + a] : F[3 * a + q];
    for (a = 0; a < 3; ++a)
        for (b = a + 1; b < 3; ++b) {
            double c[3];
            sf_cross3(c, r[a], r[b]);
            if (sf_norm3(c) > best) {
                best = sf_norm3(c);
                for (q = 0; q < 3; ++q) e[q] = c[q];
            }
        }
}

/* The cost s(t) of (HS) at t, and at t = infinity when inf is set. */
static double hs_cost(double t, int inf, double f, double fp, double a, double b, double c, double d)
{
    double l, r;
    if (inf) {
        l = f != 0.0 ? 1.0 / (f * f) : INFINITY;
        r = c * c / (a * a + fp * fp * c * c);
        return l + r;
    }
    l = t * t / (1.0 + f * f * t * t);
    r = (c * t + d) * (c * t + d) / ((a * t + b) * (a * t + b) + fp * fp * (c * t + d) * (c * t + d));
    return l + r;
}

/* The point of the line (l0, l1, l2) nearest the origin. */
static void foot_of_line(double x[3], double l0, double l1, double l2)
{
    x[0] = -l0 * l2;
    x[1] = -l1 * l2;
    x[2] = l0 * l0 + l1 * l1;
}

/* Hartley-Sturm's corrected pair for the observations ua of Pa and ub of
 * Pb: xa, xb (homogeneous pixels) on corresponding epipolar lines, of least
 * d(ua, xa)^2 + d(ub, xb)^2. 0 when F or the epipoles are degenerate. */
static int optimal_correction(double xa[3], double xb[3], const double *Pa, const double *Pb, const double *ua,
                              const double *ub)
{
    double F[9], G[9], e[3], ep[3], R[9], Rp[9], tmp[9], g[7], p1[3], p2[5], q1[3], q2[5], s1[5], s2[5];
    double roots[6], best, tbest = 0.0, f, fp, a, b, c, d, la[3], lb[3], loc[3];
    int i, j, nr, inf = 0;
    fundamental_of_cameras(F, Pa, Pb);
    /* G = Tb^-T F Ta^-1: both observations moved to the origin */
    for (i = 0; i < 3; ++i)
        for (j = 0; j < 3; ++j) G[3 * i + j] = F[3 * i + j];
    for (i = 0; i < 3; ++i) G[3 * i + 2] += F[3 * i] * ua[0] + F[3 * i + 1] * ua[1];
    for (j = 0; j < 3; ++j) G[6 + j] += G[j] * ub[0] + G[3 + j] * ub[1];
    {
        const double nG = sf_norm(G, 9);
        if (!(nG > 0.0) || !sf_all_finite(G, 9)) return 0;
        for (i = 0; i < 9; ++i) G[i] /= nG;
    }
    epipole(e, G, 0);
    epipole(ep, G, 1);
    {
        const double ne = hypot(e[0], e[1]), nep = hypot(ep[0], ep[1]);
        if (!(ne > 0.0) || !(nep > 0.0)) return 0;
        for (i = 0; i < 3; ++i) { e[i] /= ne; ep[i] /= nep; }
    }
    /* rotations taking each epipole to (1, 0, f) */
    R[0] = e[0]; R[1] = e[1]; R[2] = 0.0; R[3] = -e[1]; R[4] = e[0]; R[5] = 0.0; R[6] = 0.0; R[7] = 0.0; R[8] = 1.0;
    Rp[0] = ep[0]; Rp[1] = ep[1]; Rp[2] = 0.0; Rp[3] = -ep[1]; Rp[4] = ep[0]; Rp[5] = 0.0; Rp[6] = 0.0; Rp[7] = 0.0; Rp[8] = 1.0;
    sf_mat3_mul_a_bt(tmp, G, R);  /* G R^T */
    sf_mat3_mul(G, Rp, tmp);      /* R' G R^T: the form (HS 5) */
    f = e[2]; fp = ep[2]; a = G[4]; b = G[5]; c = G[7]; d = G[8];
    /* g(t) of (HS 6), coefficients ascending */
    p1[0] = b; p1[1] = a;                         /* a t + b */
    q1[0] = d; q1[1] = c;                         /* c t + d */
    poly_mul(s1, p1, 1, p1, 1);
    poly_mul(s2, q1, 1, q1, 1);
    for (i = 0; i < 3; ++i) s1[i] += fp * fp * s2[i]; /* (a t + b)^2 + f'^2 (c t + d)^2 */
    poly_mul(p2, s1, 2, s1, 2);                    /* its square, degree 4 */
    g[0] = 0.0;                                    /* times t: degree 5 */
    for (i = 1; i <= 5; ++i) g[i] = p2[i - 1];
    g[6] = 0.0;
    q2[0] = 1.0; q2[1] = 0.0; q2[2] = f * f;       /* 1 + f^2 t^2 */
    poly_mul(s2, q2, 2, q2, 2);                    /* squared, degree 4 */
    poly_mul(p2, p1, 1, q1, 1);                    /* (a t + b)(c t + d), degree 2 */
    {
        double prod[7];
        poly_mul(prod, s2, 4, p2, 2);
        for (i = 0; i <= 6; ++i) g[i] -= (a * d - b * c) * prod[i];
    }
    nr = real_roots(roots, g, 6);
    best = hs_cost(0.0, 1, f, fp, a, b, c, d);
    inf = 1;
    for (i = 0; i < nr; ++i) {
        const double s = hs_cost(roots[i], 0, f, fp, a, b, c, d);
        if (s < best) { best = s; tbest = roots[i]; inf = 0; }
    }
    if (!(best < INFINITY)) return 0;
    if (inf) {
        foot_of_line(la, f, 0.0, -1.0);
        foot_of_line(lb, -fp * c, a, c);
    } else {
        foot_of_line(la, tbest * f, 1.0, -tbest);
        foot_of_line(lb, -fp * (c * tbest + d), a * tbest + b, c * tbest + d);
    }
    /* back: x = T^-1 R^T x_local */
    sf_mat3_apply_t(loc, R, la);
    xa[0] = loc[0] + ua[0] * loc[2]; xa[1] = loc[1] + ua[1] * loc[2]; xa[2] = loc[2];
    sf_mat3_apply_t(loc, Rp, lb);
    xb[0] = loc[0] + ub[0] * loc[2]; xb[1] = loc[1] + ub[1] * loc[2]; xb[2] = loc[2];
    return sf_all_finite(xa, 3) && sf_all_finite(xb, 3) && xa[2] != 0.0 && xb[2] != 0.0;
}

/* The globally optimal point of the two views a, b of the track (P[k][12],
 * uv[k][2]): Hartley-Sturm's corrected pair intersected exactly (the DLT of
 * the two corrected points). 0 when degenerate. */
static int two_view_point(double X[4], const double *P, const double *uv, int a, int b, double *work,
                          size_t lwork)
{
    double xa[3], xb[3], Pp[24], up[4];
    int q;
    if (!optimal_correction(xa, xb, P + 12 * (size_t)a, P + 12 * (size_t)b, uv + 2 * (size_t)a, uv + 2 * (size_t)b))
        return 0;
    for (q = 0; q < 12; ++q) { Pp[q] = P[12 * (size_t)a + q]; Pp[12 + q] = P[12 * (size_t)b + q]; }
    up[0] = xa[0] / xa[2]; up[1] = xa[1] / xa[2]; up[2] = xb[0] / xb[2]; up[3] = xb[1] / xb[2];
    return dlt_point(X, Pp, up, 2, work, lwork) == SUBSFM_OK && sf_all_finite(X, 4);
}

/* ---- one track ----------------------------------------------------------------- */

/* Keeps the start X0 polished if its cost is below *best. */
static void try_start(double *best, double Xbest[4], const double X0[4], const double *P, const double *uv, int k)
{
    double X[4], c;
    int a;
    for (a = 0; a < 4; ++a) X[a] = X0[a];
    c = polish_point(X, P, uv, k);
    if (c < *best) {
        *best = c;
        for (a = 0; a < 4; ++a) Xbest[a] = X[a];
    }
}

/* The pairs (a, b) of views tried as starts: all when they are at most
 * TRI_MAX_PAIR_STARTS, else each view with its neighbour and with the view
 * half the track away. Returns the count; pair t is (pa[t], pb[t]). */
static int start_pairs(int *pa, int *pb, int k)
{
    int a, b, t = 0;
    if (k * (k - 1) / 2 <= TRI_MAX_PAIR_STARTS) {
        for (a = 0; a < k; ++a)
            for (b = a + 1; b < k; ++b) { pa[t] = a; pb[t] = b; ++t; }
        return t;
    }
    for (a = 0; a < k && t + 2 <= 2 * TRI_MAX_PAIR_STARTS; ++a) {
        pa[t] = a; pb[t] = (a + 1) % k; ++t;
        if (a < k / 2) { pa[t] = a; pb[t] = a + k / 2; ++t; }
    }
    return t;
}

double sf_proj_track_optimal(double X[4], const double *P, const double *uv, int k, const double *X_start,
                             double *work, size_t lwork)
{
    double best = INFINITY, Xc[4];
    int pa[2 * TRI_MAX_PAIR_STARTS], pb[2 * TRI_MAX_PAIR_STARTS];
    int t, np;
    if (X_start != NULL) try_start(&best, X, X_start, P, uv, k);
    if (dlt_point(Xc, P, uv, k, work, lwork) == SUBSFM_OK) try_start(&best, X, Xc, P, uv, k);
    np = start_pairs(pa, pb, k);
    for (t = 0; t < np; ++t)
        if (two_view_point(Xc, P, uv, pa[t], pb[t], work, lwork)) try_start(&best, X, Xc, P, uv, k);
    return best;
}
