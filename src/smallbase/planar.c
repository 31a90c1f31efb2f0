/* planar.c - translation/depth steps for planar motion (paper 000, section 3):
 * single b (6)-(9), multiple b (10)-(12), intersection (13)-(15), hybrid
 * (section 3.3) and a caller-known plane normal, and their hook into the
 * driver of sb_solve.c (sf_sb_planar_sizes, sf_sb_planar_step). See planar.h
 * for the notation, the re-derived equation (9) and the one departure
 * (U eliminated by variable projection). */
#include "planar.h"
#include "smallbase/sb_internal.h"
#include "core/linalg.h"
#include <math.h>
#include <string.h>

/* Columns of ws->vecs: single b uses 12 (hv 0-5, q3 6-8, its source 9-11). */
#define SF_PLANAR_VEC_COLS 12

static const double two_pi = 6.283185307179586476925286766559;

/* ---- small helpers ---------------------------------------------------------- */

static int max_i(int a, int b) { return a > b ? a : b; }

/* An orthonormal basis a1, a2, b of R^3 with b along bin (bin != 0). */
static void basis_around(double a1[3], double a2[3], double b[3], const double bin[3])
{
    double t[3] = { 0.0, 0.0, 0.0 }, nb = sf_norm3(bin), na;
    int k, kmin = 0;
    for (k = 0; k < 3; ++k) b[k] = bin[k] / nb;
    for (k = 1; k < 3; ++k)
        if (fabs(b[k]) < fabs(b[kmin])) kmin = k;
    t[kmin] = 1.0;
    sf_cross3(a1, b, t);
    na = sf_norm3(a1);
    for (k = 0; k < 3; ++k) a1[k] /= na;
    sf_cross3(a2, b, a1);
}

/* out = B(v) z (2np): the translational flow of v for inverse depths z, (2). */
static void flow_vector(double *out, const double v[3], const double *z, const sf_planar_ws *ws)
{
    int p, np = ws->np;
    for (p = 0; p < np; ++p) {
        out[p] = (v[2] * ws->xs[p] - v[0]) * z[p];
        out[np + p] = (v[2] * ws->ys[p] - v[1]) * z[p];
    }
}

/* c (2np x ncols, ld 2np) := Q_psi^T c: rows 3.. are then H c (H Psi = 0). */
static subsfm_status apply_h(sf_planar_ws *ws, double *c, int ncols)
{
    int n2 = 2 * ws->np;
    return sf_qr_apply('L', 'T', n2, ncols, 3, ws->qr, n2, ws->qtau, c, n2, ws->work, ws->lwork);
}

/* q (rows x ncols, ld ldq) := an orthonormal basis of the columns of src
 * (ld lds), by Gram-Schmidt applied twice. */
static subsfm_status orthonormal_columns(double *q, int ldq, const double *src, int lds, int rows,
                                         int ncols)
{
    int i, j, c, pass;
    for (j = 0; j < ncols; ++j) {
        double *v = q + (size_t)j * ldq, n0, n;
        for (i = 0; i < rows; ++i) v[i] = src[i + (size_t)j * lds];
        n0 = sqrt(sf_dot(v, v, rows));
        for (pass = 0; pass < 2; ++pass)
            for (c = 0; c < j; ++c) {
                const double *u = q + (size_t)c * ldq;
                double d = sf_dot(u, v, rows);
                for (i = 0; i < rows; ++i) v[i] -= d * u[i];
            }
        n = sqrt(sf_dot(v, v, rows));
        if (!(n > 1e-14 * n0) || !(n > 0.0)) return SUBSFM_ERR_DEGENERATE;
        for (i = 0; i < rows; ++i) v[i] /= n;
    }
    return SUBSFM_OK;
}

/* x := x - Q Q^T x for the rows-vector x and the orthonormal rows x nq Q. */
static void project_off(double *x, const double *q, int ldq, int nq, int rows)
{
    int i, c;
    for (c = 0; c < nq; ++c) {
        const double *u = q + (size_t)c * ldq;
        double d = sf_dot(u, x, rows);
        for (i = 0; i < rows; ++i) x[i] -= d * u[i];
    }
}

/* Unit eigenvector of the largest eigenvalue of the symmetric 3x3 matrix g
 * (column-major, destroyed). */
static subsfm_status top_eigenvector3(double out[3], double g[9], sf_planar_ws *ws)
{
    double w[3];
    subsfm_status st = sf_sym_eig('V', 3, g, 3, w, ws->work, ws->lwork);
    if (st != SUBSFM_OK) return st;
    out[0] = g[6]; out[1] = g[7]; out[2] = g[8];
    return SUBSFM_OK;
}

/* Leading left singular vector of the n x 3 matrix y (ld ld): y c / |y c|
 * with c the top eigenvector of y^T y. */
static subsfm_status leading_left_vector(double *out, const double *y, int n, int ld, sf_planar_ws *ws)
{
    double g[9], c[3], nrm;
    int i, j;
    subsfm_status st;
    for (i = 0; i < 3; ++i)
        for (j = 0; j < 3; ++j) g[i + 3 * j] = sf_dot(y + (size_t)i * ld, y + (size_t)j * ld, n);
    st = top_eigenvector3(c, g, ws);
    if (st != SUBSFM_OK) return st;
    for (i = 0; i < n; ++i) out[i] = c[0] * y[i] + c[1] * y[i + ld] + c[2] * y[i + 2 * (size_t)ld];
    nrm = sqrt(sf_dot(out, out, n));
    if (!(nrm > 0.0) || !isfinite(nrm)) return SUBSFM_ERR_DEGENERATE;
    for (i = 0; i < n; ++i) out[i] /= nrm;
    return SUBSFM_OK;
}

/* z := -z when sum(z) < 0 (depths positive). */
static subsfm_status make_depths_positive(double *z, int np)
{
    double s = 0.0;
    int i;
    for (i = 0; i < np; ++i) s += z[i];
    if (!(s != 0.0) || !isfinite(s)) return SUBSFM_ERR_DEGENERATE;
    if (s < 0.0)
        for (i = 0; i < np; ++i) z[i] = -z[i];
    return SUBSFM_OK;
}

/* ---- homogeneous least squares by normal equations ------------------------------
 * The systems (8)-(15) are summed block by block into their Gram matrix
 * G = sum_blocks B^T B (k x k), each block formed directly as diagonal minus
 * low rank, whose eigenvector of the smallest eigenvalue is the null vector.
 * Normal equations square the condition number, but what sets the error of
 * that eigenvector is sigma_max / sigma_2 of the stacked system (the smallest
 * is ~0), measured at about 2.5 for these projected systems: the noise-free
 * answers stay exact to ~1e-14. No block of rows is ever stored. */

typedef struct row_acc {
    double *g;       /* G (k x k, ld k) */
    int k, rows;     /* rows: of the stacked system, for the rank check */
} row_acc;

static void acc_start(row_acc *acc, sf_planar_ws *ws, int k)
{
    acc->g = ws->gram;
    acc->k = k;
    acc->rows = 0;
    memset(acc->g, 0, sizeof(double) * (size_t)k * (size_t)k);
}

/* G (symmetric, ld ldg) -= C C^T for C (n x 5, ld n), the upper triangle
 * mirrored. Row b of C is held in locals (as far as the compiler knows G
 * could alias C, so it reloaded them after every store) and each sum runs
 * over the five columns in order, as the loops it replaces did: same bits. */
static void subtract_gram5(double *G, int ldg, const double *C, int n)
{
    int a, b;
    for (b = 0; b < n; ++b) {
        const double c0 = C[b], c1 = C[b + (size_t)n], c2 = C[b + 2 * (size_t)n],
                     c3 = C[b + 3 * (size_t)n], c4 = C[b + 4 * (size_t)n];
        for (a = 0; a <= b; ++a) {
            double d = 0.0;
            d += C[a] * c0;
            d += C[a + (size_t)n] * c1;
            d += C[a + 2 * (size_t)n] * c2;
            d += C[a + 3 * (size_t)n] * c3;
            d += C[a + 4 * (size_t)n] * c4;
            G[a + (size_t)b * ldg] -= d;
            if (a != b) G[b + (size_t)a * ldg] -= d;
        }
    }
}

/* Unit eigenvector of the smallest eigenvalue of G into ws->sol[0..k):
 * inverse iteration with the Cholesky factor of G + delta I (the shift
 * leaves the eigenvectors unchanged and keeps the factor defined when G is
 * singular, the noise-free case), from the vector of ones; the full
 * eigen-decomposition when it has not settled after 60 steps. In a null
 * space of two dimensions the iterates settle on some vector of it. */
static subsfm_status acc_null_vector(row_acc *acc, sf_planar_ws *ws)
{
    int i, j, k = acc->k, it;
    double dmax = 0.0, *x = ws->sol, *prev = ws->sv, *f = ws->gram + (size_t)k * k;
    subsfm_status st;
    if (acc->rows < k - 1) return SUBSFM_ERR_DEGENERATE;
    for (i = 0; i < k; ++i)
        if (acc->g[i + (size_t)i * k] > dmax) dmax = acc->g[i + (size_t)i * k];
    if (!(dmax > 0.0) || !isfinite(dmax)) return SUBSFM_ERR_DEGENERATE;
    memcpy(f, acc->g, sizeof(double) * (size_t)k * k);
    for (i = 0; i < k; ++i) f[i + (size_t)i * k] += 1e-12 * dmax;
    if (sf_cholesky(k, f, k) == SUBSFM_OK) {
        for (i = 0; i < k; ++i) x[i] = 1.0 / sqrt((double)k);
        for (it = 0; it < 60; ++it) {
            double n, diff = 0.0, sgn;
            memcpy(prev, x, sizeof(double) * (size_t)k);
            if (sf_cholesky_solve(k, 1, f, k, x, k) != SUBSFM_OK) break;
            n = sqrt(sf_dot(x, x, k));
            if (!(n > 0.0) || !isfinite(n)) break;
            sgn = sf_dot(x, prev, k) < 0.0 ? -1.0 : 1.0;
            for (i = 0; i < k; ++i) {
                double e;
                x[i] /= n;
                e = x[i] - sgn * prev[i];
                diff += e * e;
            }
            if (diff < 1e-28) return SUBSFM_OK;
        }
    }
    memcpy(f, acc->g, sizeof(double) * (size_t)k * k);
    if ((st = sf_sym_eig('V', k, f, k, ws->sv, ws->work, ws->lwork)) != SUBSFM_OK) return st;
    for (j = 0; j < k; ++j) x[j] = f[j];
    return SUBSFM_OK;
}

/* ---- U, A and the normal ----------------------------------------------------- */

/* A = V U^-1 (3x2 = 3x2 * inverse of 2x2, column-major). */
static subsfm_status v_times_u_inverse(double A[6], const double V[6], const double U[4])
{
    double det = U[0] * U[3] - U[2] * U[1];
    double scale = fabs(U[0]) + fabs(U[1]) + fabs(U[2]) + fabs(U[3]);
    double ui[4];
    int r;
    if (!(fabs(det) > 1e-14 * scale * scale)) return SUBSFM_ERR_DEGENERATE;
    ui[0] = U[3] / det; ui[1] = -U[1] / det; ui[2] = -U[2] / det; ui[3] = U[0] / det;
    for (r = 0; r < 3; ++r) {
        A[r] = V[r] * ui[0] + V[3 + r] * ui[1];
        A[3 + r] = V[r] * ui[2] + V[3 + r] * ui[3];
    }
    return SUBSFM_OK;
}

/* U (2x2) from (5) given z and V: S U = [H_V1 z, H_V2 z] by least squares. */
static subsfm_status u_for_basis(double U[4], const double V[6], const double *z, sf_planar_ws *ws)
{
    int n2 = 2 * ws->np, r = n2 - 3, j;
    subsfm_status st;
    for (j = 0; j < 2; ++j) flow_vector(ws->vecs + (size_t)j * n2, V + 3 * j, z, ws);
    if ((st = apply_h(ws, ws->vecs, 2)) != SUBSFM_OK) return st;
    for (j = 0; j < 2; ++j) {
        memcpy(ws->ls_a + (size_t)j * r, ws->s_h + 3 + (size_t)j * n2, sizeof(double) * (size_t)r);
        memcpy(ws->ls_b + (size_t)j * r, ws->vecs + 3 + (size_t)j * n2, sizeof(double) * (size_t)r);
    }
    if ((st = sf_lstsq(r, 2, 2, ws->ls_a, r, ws->ls_b, r, ws->work, ws->lwork)) != SUBSFM_OK)
        return st == SUBSFM_ERR_RANK_DEFICIENT ? SUBSFM_ERR_DEGENERATE : st;
    U[0] = ws->ls_b[0]; U[1] = ws->ls_b[1]; U[2] = ws->ls_b[r]; U[3] = ws->ls_b[r + 1];
    return SUBSFM_OK;
}

/* A = V U^-1 with U from (5): T = V U^-1 M^T. */
static subsfm_status translations_for_basis(double A[6], const double V[6], const double *z,
                                            sf_planar_ws *ws)
{
    double U[4];
    subsfm_status st = u_for_basis(U, V, z, ws);
    return st != SUBSFM_OK ? st : v_times_u_inverse(A, V, U);
}

/* Documented sign rule of the output normal: unit, its largest-magnitude
 * component positive. */
static void orient_normal(double n[3])
{
    int k, kmax = 0;
    double nn = sf_norm3(n);
    for (k = 1; k < 3; ++k)
        if (fabs(n[k]) > fabs(n[kmax])) kmax = k;
    if (n[kmax] < 0.0) nn = -nn;
    for (k = 0; k < 3; ++k) n[k] /= nn;
}

/* ---- the systems ------------------------------------------------------------------ */

/* Re-solve (5) with every V^i fixed: H Phi(z) V^i = S U^i for z, the U^i
 * eliminated: the null vector of the stacked (I - P_S) H_{V_j^i}. z (unit,
 * positive) into ws->sol[0..np). */
static subsfm_status depths_for_bases(const double *Vs, int mv, sf_planar_ws *ws)
{
    /* H^T (I - P_S) H = I - W W^T with W = [Q1, S~] (2np x 5, orthonormal: the
     * rotational flows and the structure factor), and B(v) has two entries
     * per column, so each block adds diag(|t_q|^2) - C C^T with C = B(v)^T W
     * (np x 5): O(np^2) with no H at all (DESIGN.md "Scale"). */
    int np = ws->np, n2 = 2 * np, i, j, q, c;
    double *C = ws->vecs;
    row_acc acc;
    subsfm_status st;
    acc_start(&acc, ws, np);
    for (i = 0; i < mv; ++i)
        for (j = 0; j < 2; ++j) {
            const double *v = Vs + 6 * i + 3 * j;
            for (q = 0; q < np; ++q) {
                double dx = v[2] * ws->xs[q] - v[0], dy = v[2] * ws->ys[q] - v[1];
                acc.g[q + (size_t)q * np] += dx * dx + dy * dy;
                for (c = 0; c < 5; ++c)
                    C[q + (size_t)c * np] = dx * ws->w5[q + (size_t)c * n2] + dy * ws->w5[np + q + (size_t)c * n2];
            }
            subtract_gram5(acc.g, np, C, np);
            acc.rows += n2 - 3;
        }
    if ((st = acc_null_vector(&acc, ws)) != SUBSFM_OK) return st;
    return make_depths_positive(ws->sol, np);
}

/* The blocks N_b H_a1 and N_b H_a2 of (8)-(10), each projected off N_b S
 * (U eliminated), as normal equations. ||N_b H r|| is the norm of r
 * projected off range([Psi B(b)]); the columns of B(b) have disjoint supports
 * (point p: t_p = (b_z x_p - b_x, b_z y_p - b_y)), so the complement of
 * range(B(b)) has the orthonormal basis n_p = (-t_py, t_px) / |t_p| at each
 * point, in whose coordinates c(r)_p = n_p . r_p the operator B(a) is the
 * diagonal g(a). The block is then (I - W' W'^T) diag(g(a_j)) with W' the
 * orthonormal basis of [c(Psi), c(S)] (np x 5), and its normal equations
 * diag(g^2) - (g o W')(g o W')^T: O(np^2), no H, no QR of size np. A point at
 * the focus of expansion of b (t_p = 0) keeps only its x coordinate. */
static subsfm_status b_normal_equations(double *G, int ldg, const double a1[3], const double a2[3],
                                        const double b[3], sf_planar_ws *ws)
{
    int np = ws->np, p, q, j, c;
    double *g = ws->cbuf, *src = ws->cbuf + 2 * (size_t)np, *wq = src + 5 * (size_t)np;
    double *gw = wq + 5 * (size_t)np;
    subsfm_status st;
    for (p = 0; p < np; ++p) {
        double x = ws->xs[p], y = ws->ys[p], tx = b[2] * x - b[0], ty = b[2] * y - b[1];
        double l = sqrt(tx * tx + ty * ty), n0 = 1.0, n1 = 0.0;
        if (l > 1e-300) { n0 = -ty / l; n1 = tx / l; }
        src[p] = n0 * (-x * y) + n1 * (-(1.0 + y * y));
        src[p + np] = n0 * (1.0 + x * x) + n1 * (x * y);
        src[p + 2 * (size_t)np] = n0 * (-y) + n1 * x;
        for (q = 0; q < 2; ++q)
            src[p + (size_t)(3 + q) * np] =
                n0 * ws->s_full[p + (size_t)q * 2 * np] + n1 * ws->s_full[np + p + (size_t)q * 2 * np];
        g[p] = n0 * (a1[2] * x - a1[0]) + n1 * (a1[2] * y - a1[1]);
        g[np + p] = n0 * (a2[2] * x - a2[0]) + n1 * (a2[2] * y - a2[1]);
    }
    if ((st = orthonormal_columns(wq, np, src, np, np, 5)) != SUBSFM_OK) return st;
    for (j = 0; j < 2; ++j) {
        const double *gj = g + (size_t)j * np;
        for (c = 0; c < 5; ++c)
            for (p = 0; p < np; ++p) gw[p + (size_t)c * np] = gj[p] * wq[p + (size_t)c * np];
        for (q = 0; q < np; ++q) {
            G[q + (size_t)q * ldg] += gj[q] * gj[q];
        }
        subtract_gram5(G, ldg, gw, np);
    }
    return SUBSFM_OK;
}

/* Single b, paper 000 (6)-(9) for any b: z (unit, positive) into ws->sol,
 * the plane basis V, and v1^2 + v2^2. */
static subsfm_status single_b(double V[6], double *vsq, const double bin[3], sf_planar_ws *ws)
{
    int np = ws->np, n2 = 2 * np, r = n2 - 3, nr = np - 3, i, q, j;
    double a1[3], a2[3], b[3], *zeta1 = ws->zeta1, *gv, *g, vtv, nz, lam, v1, v2;
    row_acc acc;
    subsfm_status st;
    basis_around(a1, a2, b, bin);
    acc_start(&acc, ws, np);
    if ((st = b_normal_equations(acc.g, np, a1, a2, b, ws)) != SUBSFM_OK) return st;
    /* zeta1 = b . (x, y, 1) is an exact null vector of G for any data (the
     * additional solution of (8)): project it out with the Householder
     * reflector P0 that maps e_0 to it, rather than rely on the order of
     * eigenvectors, and take the null vector zeta2 in its complement: the
     * trailing (np-1) x (np-1) block of P0 G P0. */
    for (i = 0; i < np; ++i) zeta1[i] = b[0] * ws->xs[i] + b[1] * ws->ys[i] + b[2];
    nz = sqrt(sf_dot(zeta1, zeta1, np));
    if (!(nz > 0.0)) return SUBSFM_ERR_DEGENERATE;
    gv = ws->vecs + 2 * (size_t)n2;
    for (i = 0; i < np; ++i) gv[i] = zeta1[i] / nz;
    gv[0] += gv[0] >= 0.0 ? 1.0 : -1.0;
    vtv = sf_dot(gv, gv, np);
    {
        double *u = ws->vecs + 3 * (size_t)n2, beta = 2.0 / vtv, cvu;
        g = acc.g;
        for (i = 0; i < np; ++i) u[i] = sf_dot(g + (size_t)i * np, gv, np); /* G symmetric: row = column */
        cvu = sf_dot(gv, u, np);
        for (q = 0; q < np; ++q)
            for (i = 0; i < np; ++i)
                g[i + (size_t)q * np] += -beta * (gv[i] * u[q] + u[i] * gv[q]) + beta * beta * cvu * gv[i] * gv[q];
        for (q = 1; q < np; ++q) /* compact the trailing block to leading dimension np - 1 */
            for (i = 1; i < np; ++i) g[(i - 1) + (size_t)(q - 1) * (np - 1)] = g[i + (size_t)q * np];
    }
    acc.k = np - 1;
    acc.rows = 2 * nr;
    if ((st = acc_null_vector(&acc, ws)) != SUBSFM_OK) return st;
    {
        double *s = ws->vecs + 4 * (size_t)n2, d = 0.0; /* zeta2 = P0 [0; y] */
        s[0] = 0.0;
        for (i = 1; i < np; ++i) s[i] = ws->sol[i - 1];
        for (i = 1; i < np; ++i) d += gv[i] * s[i];
        for (i = 0; i < np; ++i) s[i] -= 2.0 * d / vtv * gv[i];
        memcpy(ws->sol, s, sizeof(double) * (size_t)np);
    }
    /* lambda, v1, v2 from (9) with z = lambda zeta1 + zeta2:
     *   lambda H_aj zeta1 + v_j H_b zeta2 + lambda v_j H_b zeta1 + H_aj zeta2 = S U_j;
     * the projector off w = H_b zeta1 and off S cancels the bilinear term and
     * U. Columns of hv: H_a1 zeta1, H_a2 zeta1, H_b zeta1, H_b zeta2,
     * H_a1 zeta2, H_a2 zeta2 (rows 3..); q3 the basis of [S, w]. */
    {
        double *hv = ws->vecs, *q3 = ws->vecs + 6 * (size_t)n2, *src = ws->vecs + 9 * (size_t)n2;
        flow_vector(hv, a1, zeta1, ws);
        flow_vector(hv + n2, a2, zeta1, ws);
        flow_vector(hv + 2 * (size_t)n2, b, zeta1, ws);
        flow_vector(hv + 3 * (size_t)n2, b, ws->sol, ws);
        flow_vector(hv + 4 * (size_t)n2, a1, ws->sol, ws);
        flow_vector(hv + 5 * (size_t)n2, a2, ws->sol, ws);
        if ((st = apply_h(ws, hv, 6)) != SUBSFM_OK) return st;
        memcpy(src, ws->s_h + 3, sizeof(double) * (size_t)r);
        memcpy(src + r, ws->s_h + 3 + n2, sizeof(double) * (size_t)r);
        memcpy(src + 2 * (size_t)r, hv + 2 * (size_t)n2 + 3, sizeof(double) * (size_t)r);
        if ((st = orthonormal_columns(q3, r, src, r, r, 3)) != SUBSFM_OK) return st;
        memset(ws->ls_a, 0, sizeof(double) * (size_t)6 * r);
        for (j = 0; j < 2; ++j) {
            double *ca = ws->ls_a + (size_t)j * r, *cv = ws->ls_a + (size_t)(1 + j) * 2 * r + (size_t)j * r;
            double *rb = ws->ls_b + (size_t)j * r;
            for (i = 0; i < r; ++i) {
                ca[i] = hv[(size_t)j * n2 + 3 + i];
                cv[i] = hv[3 * (size_t)n2 + 3 + i];
                rb[i] = -hv[(size_t)(4 + j) * n2 + 3 + i];
            }
            project_off(ca, q3, r, 3, r);
            project_off(cv, q3, r, 3, r);
            project_off(rb, q3, r, 3, r);
        }
        if ((st = sf_lstsq(2 * r, 3, 1, ws->ls_a, 2 * r, ws->ls_b, 2 * r, ws->work, ws->lwork)) != SUBSFM_OK)
            return st == SUBSFM_ERR_RANK_DEFICIENT ? SUBSFM_ERR_DEGENERATE : st;
        lam = ws->ls_b[0]; v1 = ws->ls_b[1]; v2 = ws->ls_b[2];
    }
    if (!isfinite(lam) || !isfinite(v1) || !isfinite(v2)) return SUBSFM_ERR_DEGENERATE;
    for (i = 0; i < 3; ++i) {
        V[i] = a1[i] + v1 * b[i];
        V[3 + i] = a2[i] + v2 * b[i];
    }
    *vsq = v1 * v1 + v2 * v2;
    /* "One can improve these initial estimates ... by solving (7) given v1 and v2". */
    return depths_for_bases(V, 1, ws);
}

/* m b's on a cone of angle alpha around n, at equally spaced azimuths from a
 * random phase (the paper draws them at random; equal spacing keeps them
 * apart, which the paper asks for). The phase is drawn once per solve: b's
 * redrawn at every iteration make the map of the iteration change with each
 * draw, and under noise it then never meets a tight tolerance. */
static void cone_of_b(double *bs, int m, double alpha, const double n[3], double phase)
{
    double e1[3], e2[3], nn[3];
    int i, k;
    basis_around(e1, e2, nn, n);
    for (i = 0; i < m; ++i) {
        double ph = phase + two_pi * i / m;
        for (k = 0; k < 3; ++k)
            bs[3 * i + k] = cos(alpha) * nn[k] + sin(alpha) * (cos(ph) * e1[k] + sin(ph) * e2[k]);
    }
}

/* Multiple b, Algorithm 2 step 3: z from (10), v_j^i from (11), z re-solved
 * with the V^i, the normal from the SVD of Pi, A from (12). */
static subsfm_status multiple_b(double A[6], double normal[3], const double *bs, int m, sf_planar_ws *ws)
{
    int np = ws->np, n2 = 2 * np, r = n2 - 3, i, j, q, p;
    double Vs[6 * SF_PLANAR_MAX_B], basis[9 * SF_PLANAR_MAX_B], g[9];
    row_acc acc;
    subsfm_status st;
    acc_start(&acc, ws, np);
    for (i = 0; i < m; ++i) {
        double *a1 = basis + 9 * i, *a2 = a1 + 3, *b = a1 + 6;
        basis_around(a1, a2, b, bs + 3 * i);
        if ((st = b_normal_equations(acc.g, np, a1, a2, b, ws)) != SUBSFM_OK) return st;
        acc.rows += 2 * (np - 3);
    }
    if ((st = acc_null_vector(&acc, ws)) != SUBSFM_OK) return st;
    if ((st = make_depths_positive(ws->sol, np)) != SUBSFM_OK) return st;
    /* (11) H_b z v_j = S U_j - H_aj z, with U_j eliminated: v_j minimises
     * |(I - P_S)(H_b z v_j + H_aj z)|. Per b, columns 0..2 of vecs: H_b z, H_a1 z, H_a2 z. */
    for (i = 0; i < m; ++i) {
        double *hb = ws->vecs + 3, hh;
        for (j = 0; j < 3; ++j)
            flow_vector(ws->vecs + (size_t)j * n2, basis + 9 * i + 3 * ((j + 2) % 3), ws->sol, ws);
        if ((st = apply_h(ws, ws->vecs, 3)) != SUBSFM_OK) return st;
        project_off(hb, ws->qs, r, 2, r);
        hh = sf_dot(hb, hb, r);
        if (!(hh > 0.0)) return SUBSFM_ERR_DEGENERATE;
        for (j = 0; j < 2; ++j) {
            double *ha = ws->vecs + (size_t)(1 + j) * n2 + 3, v;
            project_off(ha, ws->qs, r, 2, r);
            v = -sf_dot(hb, ha, r) / hh;
            if (!isfinite(v)) return SUBSFM_ERR_DEGENERATE;
            for (q = 0; q < 3; ++q) Vs[6 * i + 3 * j + q] = basis[9 * i + 3 * j + q] + v * basis[9 * i + 6 + q];
        }
    }
    /* "Given v_j^i one can improve the estimates for {Z^-1} and U_j^i". */
    if ((st = depths_for_bases(Vs, m, ws)) != SUBSFM_OK) return st;
    /* Normal: leading left singular vector of Pi = [pi^1 ... pi^m], each pi^i
     * normalised (a departure: the printed Pi weights a b by |pi^i|, which
     * grows as b leaves the normal). Column signs do not matter: Pi Pi^T. */
    memset(g, 0, sizeof g);
    for (i = 0; i < m; ++i) {
        double pi[3], n;
        sf_cross3(pi, Vs + 6 * i, Vs + 6 * i + 3);
        n = sf_norm3(pi);
        if (!(n > 0.0)) return SUBSFM_ERR_DEGENERATE;
        for (q = 0; q < 3; ++q)
            for (p = 0; p < 3; ++p) g[q + 3 * p] += pi[q] * pi[p] / (n * n);
    }
    if ((st = top_eigenvector3(normal, g, ws)) != SUBSFM_OK) return st;
    /* (12): A = (1/m) sum_i V^i (U^i)^-1, U^i from (5) given z. */
    memset(A, 0, 6 * sizeof(double));
    for (i = 0; i < m; ++i) {
        double Ai[6];
        if ((st = translations_for_basis(Ai, Vs + 6 * i, ws->sol, ws)) != SUBSFM_OK) return st;
        for (q = 0; q < 6; ++q) A[q] += Ai[q] / m;
    }
    return SUBSFM_OK;
}

/* (15) with U eliminated: (I - P_S)[H_x -H_y 0; H_x 0 H_z][Y_x; Y_y; Y_z] = 0,
 * then z (ws->sol[0..np), unit, positive) as the leading left singular vector
 * of [Y_x Y_y Y_z]. With M = H^T (I - P_S) H = I - W W^T the two block rows
 * B_0 = [E_x, -E_y, 0] and B_1 = [E_x, 0, E_z] give the normal equations
 *   G = B_0^T B_0 + B_1^T B_1 - C_0 C_0^T - C_1 C_1^T,  C_j = B_j^T W (3np x 5),
 * where B_0^T B_0 + B_1^T B_1 = [2I 0 diag(x); 0 I 0; diag(x) 0 diag(x^2 + y^2)]
 * (E_x^T E_y = 0, E_x^T E_z = diag(x)): O(np^2), no H formed. When a
 * component of pi is zero the null space has two dimensions ((15) has the
 * two solutions of the paper); every vector in it still gives [Y_x Y_y Y_z]
 * of rank one along z, so any null vector will do. */
static subsfm_status intersection_depths(sf_planar_ws *ws)
{
    int np = ws->np, n2 = 2 * np, k = 3 * np, q, c;
    double *C = ws->cbuf; /* 3np x 5: fits np (2np + 2) for np >= 7 */
    row_acc acc;
    subsfm_status st;
    acc_start(&acc, ws, k);
    for (q = 0; q < np; ++q) {
        double x = ws->xs[q], y = ws->ys[q];
        acc.g[q + (size_t)q * k] = 2.0;
        acc.g[np + q + (size_t)(np + q) * k] = 1.0;
        acc.g[2 * np + q + (size_t)(2 * np + q) * k] = x * x + y * y;
        acc.g[q + (size_t)(2 * np + q) * k] = acc.g[2 * np + q + (size_t)q * k] = x;
    }
    for (c = 0; c < 5; ++c) /* C_0 = [W_x; -W_y; 0] */
        for (q = 0; q < np; ++q) {
            C[q + (size_t)c * k] = ws->w5[q + (size_t)c * n2];
            C[np + q + (size_t)c * k] = -ws->w5[np + q + (size_t)c * n2];
            C[2 * np + q + (size_t)c * k] = 0.0;
        }
    subtract_gram5(acc.g, k, C, k);
    for (c = 0; c < 5; ++c) /* C_1 = [W_x; 0; x W_x + y W_y] */
        for (q = 0; q < np; ++q) {
            double wx = ws->w5[q + (size_t)c * n2], wy = ws->w5[np + q + (size_t)c * n2];
            C[q + (size_t)c * k] = wx;
            C[np + q + (size_t)c * k] = 0.0;
            C[2 * np + q + (size_t)c * k] = ws->xs[q] * wx + ws->ys[q] * wy;
        }
    subtract_gram5(acc.g, k, C, k);
    acc.rows = 2 * (n2 - 3);
    if ((st = acc_null_vector(&acc, ws)) != SUBSFM_OK) return st;
    memcpy(ws->vecs, ws->sol, sizeof(double) * 3 * (size_t)np);
    if ((st = leading_left_vector(ws->sol, ws->vecs, np, np, ws)) != SUBSFM_OK) return st;
    return make_depths_positive(ws->sol, np);
}

/* out (2np) := (I - W W^T) v: H^T (I - P_S) H applied to a displacement-space vector. */
static void project_off_w(double *out, const double *v, const sf_planar_ws *ws)
{
    int n2 = 2 * ws->np;
    memcpy(out, v, sizeof(double) * (size_t)n2);
    project_off(out, ws->w5, n2, 5, n2);
}

/* E_w z in displacement space for w = 0 (x: [z; 0]), 1 (y: [0; z]), 2 (z: [x z; y z]),
 * so that H_w z = H E_w z. */
static void e_times(double *out, int w, const double *z, const sf_planar_ws *ws)
{
    int np = ws->np, p;
    for (p = 0; p < np; ++p) {
        out[p] = w == 0 ? z[p] : w == 1 ? 0.0 : ws->xs[p] * z[p];
        out[np + p] = w == 0 ? 0.0 : w == 1 ? z[p] : ws->ys[p] * z[p];
    }
}

/* Given z (ws->sol[0..np)): B from the leading left singular vector of
 * I = [N_s H_x z, N_s H_y z, -N_s H_z z], then z and pi from (13) given B, as
 * the null vector of [N_s H_w, -B e_w^T] stacked over w = x, y, z. Written in
 * displacement space with M = H^T (I - P_S) H = I - W W^T (W = [Q1, S~]), so
 * that no H is formed: I^T I = [(E_w z)^T M (E_w' z)], B = M u / |M u| with
 * u = sum_w s_w c_w E_w z, and the normal equations of (13) are
 * [sum_w E_w^T M E_w, -s_w E_w^T B; ., I3] (s = +1, +1, -1). The new z
 * replaces ws->sol[0..np); the unit pi goes to normal. */
static subsfm_status intersection_normal(double normal[3], sf_planar_ws *ws)
{
    int np = ws->np, n2 = 2 * np, k = np + 3, q, p, w, v, c;
    const double sgn[3] = { 1.0, 1.0, -1.0 };
    double *ez = ws->vecs, *mez = ws->vecs + 3 * (size_t)n2, *bt = ws->vecs + 6 * (size_t)n2;
    double *ew = ws->vecs + 7 * (size_t)n2; /* E_w^T W, np x 5, for one w */
    double g3[9], cvec[3], nb, nn;
    row_acc acc;
    subsfm_status st;
    for (w = 0; w < 3; ++w) {
        e_times(ez + (size_t)w * n2, w, ws->sol, ws);
        project_off_w(mez + (size_t)w * n2, ez + (size_t)w * n2, ws);
    }
    for (w = 0; w < 3; ++w)
        for (v = 0; v < 3; ++v)
            g3[w + 3 * v] = sgn[w] * sgn[v] * sf_dot(ez + (size_t)w * n2, mez + (size_t)v * n2, n2);
    if ((st = top_eigenvector3(cvec, g3, ws)) != SUBSFM_OK) return st;
    for (p = 0; p < n2; ++p)
        bt[p] = sgn[0] * cvec[0] * mez[p] + sgn[1] * cvec[1] * mez[p + n2] + sgn[2] * cvec[2] * mez[p + 2 * (size_t)n2];
    nb = sqrt(sf_dot(bt, bt, n2));
    if (!(nb > 0.0) || !isfinite(nb)) return SUBSFM_ERR_DEGENERATE;
    for (p = 0; p < n2; ++p) bt[p] /= nb;
    acc_start(&acc, ws, k);
    for (w = 0; w < 3; ++w) {
        for (q = 0; q < np; ++q) {
            double ex = w == 0 ? 1.0 : w == 1 ? 0.0 : ws->xs[q];
            double ey = w == 0 ? 0.0 : w == 1 ? 1.0 : ws->ys[q];
            acc.g[q + (size_t)q * k] += ex * ex + ey * ey;
            for (c = 0; c < 5; ++c)
                ew[q + (size_t)c * np] = ex * ws->w5[q + (size_t)c * n2] + ey * ws->w5[np + q + (size_t)c * n2];
            /* -s_w E_w^T B */
            acc.g[q + (size_t)(np + w) * k] = acc.g[np + w + (size_t)q * k] =
                -sgn[w] * (ex * bt[q] + ey * bt[np + q]);
        }
        subtract_gram5(acc.g, k, ew, np);
        acc.g[np + w + (size_t)(np + w) * k] = 1.0;
    }
    acc.rows = 3 * (n2 - 3);
    if ((st = acc_null_vector(&acc, ws)) != SUBSFM_OK) return st;
    for (q = 0; q < 3; ++q) normal[q] = ws->sol[np + q];
    nn = sf_norm3(normal);
    if (!(nn > 0.0) || !isfinite(nn)) return SUBSFM_ERR_DEGENERATE;
    for (q = 0; q < 3; ++q) normal[q] /= nn;
    return make_depths_positive(ws->sol, np);
}

/* A for the plane with this normal: V spans the plane, T = V U^-1 M^T. */
static subsfm_status translations_for_normal(double A[6], const double *z, const double normal[3],
                                             sf_planar_ws *ws)
{
    double V[6], b[3];
    basis_around(V, V + 3, b, normal);
    return translations_for_basis(A, V, z, ws);
}

/* Algorithm 2 step 1(c): the single-b solution along X, Y or Z with the
 * smallest v1^2 + v2^2. Its z is left in ws->sol, its A and normal in the
 * outputs. */
static subsfm_status best_axis_single_b(double A[6], double normal[3], sf_planar_ws *ws)
{
    double best = HUGE_VAL;
    int axis, found = 0;
    subsfm_status last = SUBSFM_ERR_DEGENERATE;
    for (axis = 0; axis < 3; ++axis) {
        double b[3] = { 0.0, 0.0, 0.0 }, V[6], vsq, Ab[6];
        subsfm_status st;
        b[axis] = 1.0;
        st = single_b(V, &vsq, b, ws);
        if (st == SUBSFM_OK) st = translations_for_basis(Ab, V, ws->sol, ws);
        if (st != SUBSFM_OK) {
            if (st != SUBSFM_ERR_DEGENERATE) return st;
            last = st;
            continue;
        }
        if (vsq < best) {
            best = vsq;
            memcpy(A, Ab, sizeof Ab);
            sf_cross3(normal, V, V + 3);
            memcpy(ws->zkeep, ws->sol, sizeof(double) * (size_t)ws->np);
            found = 1;
        }
    }
    if (!found) return last;
    memcpy(ws->sol, ws->zkeep, sizeof(double) * (size_t)ws->np);
    return SUBSFM_OK;
}

/* ---- the step ------------------------------------------------------------------------ */

void sf_planar_state_init(sf_planar_state *st, uint64_t seed)
{
    memset(st, 0, sizeof *st);
    st->initialised = 1;
    sf_rng_seed(&st->rng, seed);
}

void sf_planar_layout(sf_arena *a, int np, int method, sf_planar_ws *ws)
{
    int n2 = 2 * np, r = n2 - 3, kmax = np + 3;
    size_t lw;
    int *ov = &a->overflow; /* products of counts can exceed a 32-bit size_t */
    if (method == SF_PLANAR_INTERSECTION) kmax = max_i(kmax, 3 * np);
    ws->np = np;
    ws->kmax = kmax;
    /* Minimal LAPACK scratch (the unblocked paths are as fast at these sizes):
     * dormqr ncols, dgeqrf ncols, dgels mn + max(mn, nrhs), dsyev 3k - 1. */
    lw = (size_t)max_i(max_i(n2 + 2, SF_PLANAR_VEC_COLS), max_i(3 * kmax, 8));
    ws->lwork = lw;
    ws->s_full = sf_arena_doubles(a, (size_t)n2 * 2);
    ws->s_h = sf_arena_doubles(a, (size_t)n2 * 2);
    ws->qs = sf_arena_doubles(a, (size_t)r * 2);
    ws->cbuf = sf_arena_doubles(a, sf_size_mul((size_t)np, (size_t)n2 + 2, ov));
    ws->vecs = sf_arena_doubles(a, (size_t)n2 * SF_PLANAR_VEC_COLS);
    ws->gram = sf_arena_doubles(a, sf_size_mul3(2, (size_t)kmax, (size_t)kmax, ov)); /* G and its factor */
    ws->sol = sf_arena_doubles(a, (size_t)kmax);
    ws->sv = sf_arena_doubles(a, (size_t)kmax);
    ws->ls_a = sf_arena_doubles(a, (size_t)6 * r);
    ws->ls_b = sf_arena_doubles(a, (size_t)2 * r);
    ws->zkeep = sf_arena_doubles(a, (size_t)np);
    ws->zeta1 = sf_arena_doubles(a, (size_t)np);
    ws->w5 = sf_arena_doubles(a, (size_t)n2 * 5);
    ws->work = sf_arena_doubles(a, lw);
}

subsfm_status sf_planar_step(double *z, double A[6], double normal[3], const double *xs,
                             const double *ys, int np, const double *qr, const double *qtau,
                             const double *S_full, const sf_planar_params *p, sf_planar_state *st,
                             sf_planar_ws *ws)
{
    int n2 = 2 * np, m = p->m;
    double An[6], nrm[3];
    subsfm_status s;
    if (np < SF_PLANAR_MIN_POINTS || np != ws->np || m < 1 || m > SF_PLANAR_MAX_B) return SUBSFM_ERR_INTERNAL;
    if (p->method == SF_PLANAR_INTERSECTION && ws->kmax < 3 * np) return SUBSFM_ERR_INTERNAL;
    ws->xs = xs;
    ws->ys = ys;
    ws->qr = qr;
    ws->qtau = qtau;
    memcpy(ws->s_full, S_full, sizeof(double) * (size_t)n2 * 2);
    memcpy(ws->s_h, S_full, sizeof(double) * (size_t)n2 * 2);
    if ((s = apply_h(ws, ws->s_h, 2)) != SUBSFM_OK) return s;
    if ((s = orthonormal_columns(ws->qs, n2 - 3, ws->s_h + 3, n2, n2 - 3, 2)) != SUBSFM_OK) return s;
    {
        /* W = [Q1, S~]: Q1 = Q_psi [I3; 0], then S_full orthonormalised against it */
        double *src = ws->ls_a; /* 2np x 5 (fits: ls_a has 6(2np-3) >= 10np doubles for np >= 9) */
        int j;
        memset(src, 0, sizeof(double) * (size_t)n2 * 3);
        for (j = 0; j < 3; ++j) src[j + (size_t)j * n2] = 1.0;
        s = sf_qr_apply('L', 'N', n2, 3, 3, qr, n2, qtau, src, n2, ws->work, ws->lwork);
        if (s != SUBSFM_OK) return s;
        memcpy(src + (size_t)3 * n2, S_full, sizeof(double) * (size_t)n2 * 2);
        if ((s = orthonormal_columns(ws->w5, n2, src, n2, n2, 5)) != SUBSFM_OK) return s;
    }

    switch (p->method) {
    case SF_PLANAR_KNOWN_NORMAL: {
        double V[6], b[3];
        basis_around(V, V + 3, b, p->known_normal);
        if ((s = depths_for_bases(V, 1, ws)) != SUBSFM_OK) return s;
        if ((s = translations_for_basis(An, V, ws->sol, ws)) != SUBSFM_OK) return s;
        memcpy(nrm, b, sizeof nrm);
        break;
    }
    case SF_PLANAR_SINGLE_B:
        if (p->axis >= 0 && p->axis < 3) {
            double b[3] = { 0.0, 0.0, 0.0 }, V[6], vsq;
            b[p->axis] = 1.0;
            if ((s = single_b(V, &vsq, b, ws)) != SUBSFM_OK) return s;
            if ((s = translations_for_basis(An, V, ws->sol, ws)) != SUBSFM_OK) return s;
            sf_cross3(nrm, V, V + 3);
        } else if ((s = best_axis_single_b(An, nrm, ws)) != SUBSFM_OK) {
            /* every iteration: the best of b = X, Y, Z (Algorithm 2 step 1(c)) */
            return s;
        }
        break;
    case SF_PLANAR_MULTIPLE_B:
    case SF_PLANAR_HYBRID: {
        double bs[3 * SF_PLANAR_MAX_B], start[3];
        if (st->have_normal) {
            memcpy(start, st->normal, sizeof start);
        } else if ((s = best_axis_single_b(An, start, ws)) != SUBSFM_OK) {
            return s;
        }
        if (!st->have_phase) {
            st->phase = two_pi * sf_rng_uniform(&st->rng);
            st->have_phase = 1;
        }
        cone_of_b(bs, m, p->alpha, start, st->phase);
        if (m == 1) {
            /* one b leaves the extra solution of (8) in the null space of (10):
             * the single-b algorithm with that b resolves it */
            double V[6], vsq;
            if ((s = single_b(V, &vsq, bs, ws)) != SUBSFM_OK) return s;
            if ((s = translations_for_basis(An, V, ws->sol, ws)) != SUBSFM_OK) return s;
            sf_cross3(nrm, V, V + 3);
        } else if ((s = multiple_b(An, nrm, bs, m, ws)) != SUBSFM_OK) {
            return s;
        }
        if (p->method == SF_PLANAR_HYBRID) {
            /* Section 3.3: keep the depths of the multiple-b step; the normal
             * from (13) and T from (5) with it. */
            memcpy(ws->zkeep, ws->sol, sizeof(double) * (size_t)np);
            if ((s = intersection_normal(nrm, ws)) != SUBSFM_OK) return s;
            memcpy(ws->sol, ws->zkeep, sizeof(double) * (size_t)np);
            if ((s = translations_for_normal(An, ws->sol, nrm, ws)) != SUBSFM_OK) return s;
        }
        break;
    }
    case SF_PLANAR_INTERSECTION:
        if ((s = intersection_depths(ws)) != SUBSFM_OK) return s;
        if ((s = intersection_normal(nrm, ws)) != SUBSFM_OK) return s;
        if ((s = translations_for_normal(An, ws->sol, nrm, ws)) != SUBSFM_OK) return s;
        break;
    default:
        return SUBSFM_ERR_INTERNAL;
    }
    if (!sf_all_finite(ws->sol, (size_t)np) || !sf_all_finite(An, 6) || !sf_all_finite(nrm, 3) ||
        !(sf_norm3(nrm) > 0.0))
        return SUBSFM_ERR_DEGENERATE;
    orient_normal(nrm);
    memcpy(st->normal, nrm, sizeof nrm);
    st->have_normal = 1;
    memcpy(z, ws->sol, sizeof(double) * (size_t)np);
    memcpy(A, An, sizeof An);
    memcpy(normal, nrm, sizeof nrm);
    return SUBSFM_OK;
}

/* ---- the hook into the driver of sb_solve.c (sb_internal.h) ------------------------
 * persist (doubles): the sf_planar_state, then the refit basis V (3x2) and its
 * coefficients M (2 x n) with Tw = V M, then a candidate: zeta (np), V (6),
 * M (2n), Tw (3n). Only the state lives across iterations: the previous
 * iterate comes from the driver (st->zeta, st->Tw). */

static size_t state_doubles(void) { return (sizeof(sf_planar_state) + sizeof(double) - 1) / sizeof(double); }

static int planar_method_of(int sb_method)
{
    switch (sb_method) {
    case SUBSFM_SB_METHOD_SINGLE_B: return SF_PLANAR_SINGLE_B;
    case SUBSFM_SB_METHOD_MULTIPLE_B: return SF_PLANAR_MULTIPLE_B;
    case SUBSFM_SB_METHOD_INTERSECTION: return SF_PLANAR_INTERSECTION;
    case SUBSFM_SB_METHOD_HYBRID: return SF_PLANAR_HYBRID;
    default: return -1;
    }
}

subsfm_status sf_sb_planar_sizes(int method, int np, int nf, size_t *scratch_doubles,
                                 size_t *persist_doubles)
{
    sf_arena a;
    sf_planar_ws ws;
    size_t n = nf > 1 ? (size_t)nf - 1 : 1;
    int pm = planar_method_of(method);
    if (pm < 0) return SUBSFM_ERR_BAD_OPTION;
    sf_arena_measure(&a);
    sf_arena_doubles(&a, (size_t)4 * np); /* S_full */
    sf_planar_layout(&a, np, pm, &ws);
    if (a.overflow) return SUBSFM_ERR_SIZE_OVERFLOW;
    *scratch_doubles = a.used / sizeof(double) + 1;
    *persist_doubles = state_doubles() + 12 + 4 * n + (size_t)np + 3 * n + 9 * (n + 1) + 3 * n + np;
    return SUBSFM_OK;
}

static void basis_times_coefficients(double *Tw, const double V[6], const double *M, int n)
{
    int i, k;
    for (i = 0; i < n; ++i)
        for (k = 0; k < 3; ++k) Tw[3 * i + k] = V[k] * M[2 * i] + V[3 + k] * M[2 * i + 1];
}

/* V (3x2) and M (2 x n) with V M the best rank-2 approximation of Tw (3 x n):
 * V the two leading eigenvectors of Tw Tw^T, M = V^T Tw. */
static subsfm_status rank2_basis(double V[6], double *M, const double *Tw, int n)
{
    double g[9], w[3], work[16];
    int i, j, k;
    subsfm_status s;
    memset(g, 0, sizeof g);
    for (i = 0; i < n; ++i)
        for (j = 0; j < 3; ++j)
            for (k = 0; k < 3; ++k) g[j + 3 * k] += Tw[3 * i + j] * Tw[3 * i + k];
    if ((s = sf_sym_eig('V', 3, g, 3, w, work, 16)) != SUBSFM_OK) return s;
    memcpy(V, g + 6, 3 * sizeof(double)); /* largest eigenvalue first */
    memcpy(V + 3, g + 3, 3 * sizeof(double));
    for (i = 0; i < n; ++i)
        for (j = 0; j < 2; ++j) M[2 * i + j] = sf_dot3(V + 3 * j, Tw + 3 * i);
    return SUBSFM_OK;
}

/* The start of the multiple-b iteration (Algorithm 2 step 1(c)): the paper
 * keeps the axis single-b solution with the smallest v1^2 + v2^2, which under
 * noise often picks an axis lying almost in the plane of motion and a normal
 * far off. Here each axis candidate (z, T) is scored by what the iteration
 * itself minimises next, the image residual of (1) after the rotation fit,
 * and the best one's normal starts the cone. tmp: 9 nf + 3 n + np doubles. */
static subsfm_status start_normal_by_residual(sf_planar_state *ps, const sf_sb_state *st,
                                              const double *S_full, const sf_planar_params *prm0,
                                              sf_planar_ws *ws, double *tmp)
{
    const int np = st->np, n = st->n, nf = st->nf;
    double *R = tmp, *T = R + 9 * (size_t)nf, *z = T + 3 * (size_t)n, best = HUGE_VAL, best_n[3];
    sf_planar_params prm = *prm0;
    int axis, i, k, found = 0;
    prm.method = SF_PLANAR_SINGLE_B;
    for (axis = 0; axis < 3; ++axis) {
        sf_planar_state trial = *ps;
        double A[6], nrm[3], res;
        subsfm_status s;
        prm.axis = axis;
        s = sf_planar_step(z, A, nrm, st->xs, st->ys, np, st->qr, st->qtau, S_full, &prm, &trial, ws);
        if (s == SUBSFM_ERR_DEGENERATE) continue;
        if (s != SUBSFM_OK) return s;
        for (i = 0; i < n; ++i)
            for (k = 0; k < 3; ++k)
                T[3 * i + k] = A[k] * st->Vt[(size_t)i * st->kmin] + A[3 + k] * st->Vt[1 + (size_t)i * st->kmin];
        if (st->opts->whiten) sf_sb_whiten_columns(T, 3, n, 3, 1);
        sf_mat3_identity(R);
        s = SUBSFM_OK;
        for (i = 1; i < nf && s == SUBSFM_OK; ++i)
            s = sf_sb_rotation_step(R + 9 * (size_t)i, st->x, np, i, T + 3 * (size_t)(i - 1), z);
        if (s != SUBSFM_OK) continue;
        res = sf_sb_reprojection_rms(st->x, np, nf, R, T, z);
        if (isfinite(res) && res < best) {
            best = res;
            memcpy(best_n, nrm, sizeof best_n);
            found = 1;
        }
    }
    if (!found) return SUBSFM_OK; /* the method's own start */
    memcpy(ps->normal, best_n, sizeof best_n);
    ps->have_normal = 1;
    return SUBSFM_OK;
}

/* The refit's step from the start (zs, Vs, Ms) to (st->zeta, V, M) when it
 * makes an inverse depth non-positive (measured: 3 of 1000 scenes at 2 px,
 * tau 0.1-0.2, then failed with POINT_AT_INFINITY): the step is shortened to
 * half the fraction that reaches the first zero depth, and halved again
 * (at most 4 times) until the cost of (2) falls below the start's; when
 * none does, the start is kept. Keeping the start outright, as before,
 * left the iterate unchanged, which the driver reads as converged: on 1 of
 * 1000 scenes at 2 px the solve then stopped after 3 iterations, 42 degrees
 * off in translation, where the shortened step goes on to the solution of
 * the data (20 degrees, as the optimal algorithm). tmp: np + 6 + 5n doubles. */
static void refit_inside_positive_depths(sf_sb_state *st, double V[6], double *M, const double *zs,
                                         const double Vs[6], const double *Ms, double *tmp)
{
    const int np = st->np, n = st->n;
    double *zt = tmp, *Vt = zt + np, *Mt = Vt + 6, *Tt = Mt + 2 * (size_t)n, t = HUGE_VAL, cost_start;
    int i, tries;
    for (i = 0; i < np; ++i) {
        if (!(zs[i] > 0.0)) return; /* the start itself is not inside: leave the refit's answer */
        if (!isfinite(st->zeta[i])) {
            t = 0.0; /* no step to shorten: the start */
        } else if (!(st->zeta[i] > 0.0)) {
            double f = zs[i] / (zs[i] - st->zeta[i]); /* in (0, 1]: where depth i reaches zero */
            if (f < t) t = f;
        }
    }
    if (t == HUGE_VAL) return; /* every depth positive */
    basis_times_coefficients(Tt, Vs, Ms, n);
    cost_start = sf_sb_cost(zs, Tt, st->A, st->q1, st->xs, st->ys, np, n, st->scratch);
    for (tries = 0, t *= 0.5; tries < 5 && t > 0.0; ++tries, t *= 0.5) {
        double c;
        for (i = 0; i < np; ++i) zt[i] = zs[i] + t * (st->zeta[i] - zs[i]);
        for (i = 0; i < 6; ++i) Vt[i] = Vs[i] + t * (V[i] - Vs[i]);
        for (i = 0; i < 2 * n; ++i) Mt[i] = Ms[i] + t * (M[i] - Ms[i]);
        basis_times_coefficients(Tt, Vt, Mt, n);
        c = sf_sb_cost(zt, Tt, st->A, st->q1, st->xs, st->ys, np, n, st->scratch);
        if (c < cost_start) break;
    }
    if (tries == 5 || !(t > 0.0)) { /* no shorter step lowers the cost: the start */
        memcpy(zt, zs, sizeof(double) * (size_t)np);
        memcpy(Vt, Vs, sizeof(double) * 6);
        memcpy(Mt, Ms, sizeof(double) * 2 * (size_t)n);
    }
    memcpy(st->zeta, zt, sizeof(double) * (size_t)np);
    memcpy(V, Vt, sizeof(double) * 6);
    memcpy(M, Mt, sizeof(double) * 2 * (size_t)n);
}

/* The method's linear estimate (zc, its basis Vc = A, coefficients Mc from
 * the right singular vectors, Twc = Vc Mc, the normal) from the current SVD.
 * Returns a failure of the set-up; *step is the status of the estimate. */
static subsfm_status planar_candidate(subsfm_status *step, double *zc, double *Vc, double *Mc,
                                      double *Twc, double nrm[3], int pm, const sf_sb_state *st,
                                      sf_planar_state *ps)
{
    const int np = st->np, n = st->n, n2 = 2 * np;
    const subsfm_sb_options *o = st->opts;
    double A[6], *S_full;
    sf_planar_params prm;
    sf_planar_ws ws;
    sf_arena a;
    subsfm_status s;
    int i, j;
    prm.method = o->use_known_normal ? SF_PLANAR_KNOWN_NORMAL : pm;
    prm.m = o->multiple_b_count;
    prm.alpha = o->multiple_b_alpha_deg * (two_pi / 360.0);
    memcpy(prm.known_normal, o->known_normal, sizeof prm.known_normal);
    prm.axis = -1;
    sf_arena_init(&a, st->scratch, st->scratch_doubles * sizeof(double));
    S_full = sf_arena_doubles(&a, (size_t)4 * np);
    sf_planar_layout(&a, np, pm, &ws);
    if (a.exhausted || a.overflow || S_full == NULL) return SUBSFM_ERR_INTERNAL;
    /* S_full = H^T S diag(s): the left factor of A = P D W in 2np-space. */
    for (j = 0; j < 2; ++j)
        for (i = 0; i < n2; ++i) S_full[i + (size_t)j * n2] = st->S[i + (size_t)j * n2] * st->s[j];
    if (!ps->have_normal && (pm == SF_PLANAR_MULTIPLE_B || pm == SF_PLANAR_HYBRID) &&
        prm.method != SF_PLANAR_KNOWN_NORMAL) {
        s = start_normal_by_residual(ps, st, S_full, &prm, &ws, Twc + 3 * (size_t)n);
        if (s != SUBSFM_OK) return s;
    }
    *step = sf_planar_step(zc, A, nrm, st->xs, st->ys, np, st->qr, st->qtau, S_full, &prm, ps, &ws);
    if (*step == SUBSFM_OK) {
        /* T W = A M^T: the candidate basis is A, its coefficients the right
         * singular vectors (Mc 2 x n). */
        memcpy(Vc, A, sizeof A);
        for (i = 0; i < n; ++i) {
            Mc[2 * i] = st->Vt[(size_t)i * st->kmin];
            Mc[2 * i + 1] = st->Vt[1 + (size_t)i * st->kmin];
        }
        basis_times_coefficients(Twc, Vc, Mc, n);
    }
    return SUBSFM_OK;
}

subsfm_status sf_sb_planar_step(int method, sf_sb_state *st)
{
    const int np = st->np, n = st->n;
    const subsfm_sb_options *o = st->opts;
    sf_planar_state *ps = (sf_planar_state *)(void *)st->persist;
    double *V = st->persist + state_doubles(), *M = V + 6;
    double *zc = M + 2 * (size_t)n, *Vc = zc + np, *Mc = Vc + 6, *Twc = Mc + 2 * (size_t)n;
    double nrm[3], cost_new, cost_old = HUGE_VAL, cost, mean = 0.0;
    subsfm_status s = SUBSFM_ERR_DEGENERATE; /* no linear estimate */
    int i, take_new, pm = planar_method_of(method), linear = !sf_sb_refit_only(st);
    if (pm < 0) return SUBSFM_ERR_BAD_OPTION;
    if (np < SF_PLANAR_MIN_POINTS) return SUBSFM_ERR_BAD_SIZE;
    if (linear) {
        /* a new linear estimate (converging, only the refit of the previous
         * iterate runs: sf_sb_refit_only) */
        subsfm_status setup;
        if (st->kmin < 2 || !(st->s[1] > 0.0)) return SUBSFM_ERR_DEGENERATE;
        if (!ps->initialised) sf_planar_state_init(ps, o->seed);
        setup = planar_candidate(&s, zc, Vc, Mc, Twc, nrm, pm, st, ps);
        if (setup != SUBSFM_OK) return setup;
        if (s != SUBSFM_OK && !st->have_estimate) return s;
    }
    /* The safeguard of the general solver: keep the previous iterate when the
     * new one fits the current displacements worse (or the step failed), and
     * refit from it. Without the refit (refit_steps = 0, the paper's
     * iteration) a rejected step leaves the iterate unchanged, which the
     * driver reads as converged: there only a step that fails or raises the
     * cost fourfold is rejected (measured: it turns the paper iteration's
     * divergences under noise into answers, without stopping it early). */
    cost_new = s == SUBSFM_OK ? sf_sb_cost(zc, Twc, st->A, st->q1, st->xs, st->ys, np, n, st->scratch) : HUGE_VAL;
    if (st->have_estimate) {
        /* the previous iterate as the driver left it (it may have been
         * accelerated or pulled back): its rank-2 part V M */
        s = rank2_basis(V, M, st->Tw, n);
        if (s != SUBSFM_OK) return s;
        basis_times_coefficients(st->Tw, V, M, n);
        if (linear) cost_old = sf_sb_cost(st->zeta, st->Tw, st->A, st->q1, st->xs, st->ys, np, n, st->scratch);
    }
    take_new = linear && (!st->have_estimate || cost_new < cost_old ||
                          (o->refit_steps == 0 && cost_new < 4.0 * cost_old));
    if (take_new) {
        memcpy(st->zeta, zc, sizeof(double) * (size_t)np);
        memcpy(V, Vc, sizeof(double) * 6);
        memcpy(M, Mc, sizeof(double) * 2 * (size_t)n);
    }
    if (o->refit_steps > 0) {
        /* the refit may push a far point's inverse depth through zero at
         * low signal: then only the part of its step that keeps every depth
         * positive is taken (refit_inside_positive_depths; the candidate
         * slots hold the start meanwhile) */
        memcpy(zc, st->zeta, sizeof(double) * (size_t)np);
        memcpy(Vc, V, sizeof(double) * 6);
        memcpy(Mc, M, sizeof(double) * 2 * (size_t)n);
        s = sf_sb_refit(st->zeta, V, M, st->Tw, &cost, SF_SB_REFIT_BASIS, 2, o->refit_steps, st->A,
                        st->q1, st->xs, st->ys, np, n, st->scratch, st->scratch_doubles);
        if (s != SUBSFM_OK) return s;
        refit_inside_positive_depths(st, V, M, zc, Vc, Mc, Twc + 3 * (size_t)n);
    }
    basis_times_coefficients(st->Tw, V, M, n);
    /* The normal: the method's own when its estimate stands as it came, else
     * that of the basis the refit (or the previous iterate) left. */
    if (!take_new || o->refit_steps > 0) sf_cross3(nrm, V, V + 3);
    if (!(sf_norm3(nrm) > 0.0) || !sf_all_finite(nrm, 3)) return SUBSFM_ERR_DEGENERATE;
    orient_normal(nrm);
    memcpy(st->normal, nrm, sizeof nrm);
    memcpy(ps->normal, nrm, sizeof nrm);
    ps->have_normal = 1;
    for (i = 0; i < np; ++i) mean += st->zeta[i] / np;
    s = sf_sb_normalise_scale(st->zeta, st->Tw, np, n);
    if (s != SUBSFM_OK) return s;
    for (i = 0; i < 2 * n; ++i) M[i] *= mean;
    return SUBSFM_OK;
}
