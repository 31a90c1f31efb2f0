/* planar_algebra.c - the linear algebra the planar systems of paper 000,
 * section 3 share (planar_steps.c): plane bases, translational flows, H
 * applied with the reflectors of Psi, Gram-Schmidt, the homogeneous least
 * squares' null vector (planar_structured.c), U and A from (5), the sign rule of the normal,
 * and the workspace of one planar solve. Notation in planar.h. */
#include "planar.h"
#include "core/linalg.h"
#include <math.h>
#include <string.h>

static int max_i(int a, int b) { return a > b ? a : b; }

/* An orthonormal basis a1, a2, b of R^3 with b along bin (bin != 0). */
void sf_planar_basis_around(double a1[3], double a2[3], double b[3], const double bin[3])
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
void sf_planar_flow_vector(double *out, const double v[3], const double *z, const sf_planar_ws *ws)
{
    int p, np = ws->np;
    for (p = 0; p < np; ++p) {
        out[p] = (v[2] * ws->xs[p] - v[0]) * z[p];
        out[np + p] = (v[2] * ws->ys[p] - v[1]) * z[p];
    }
}

/* c (2np x ncols, ld 2np) := Q_psi^T c: rows 3.. are then H c (H Psi = 0). */
subsfm_status sf_planar_apply_h(sf_planar_ws *ws, double *c, int ncols)
{
    int n2 = 2 * ws->np;
    return sf_qr_apply('L', 'T', n2, ncols, 3, ws->qr, n2, ws->qtau, c, n2, ws->work, ws->lwork);
}

/* v := v - d u, and returns w . v of the updated v (w = NULL: v . v) in the
 * same pass: the bits of the update followed by sf_dot. */
static double update_then_dot(double *v, double d, const double *u, const double *w, int rows)
{
    double s = 0.0;
    int i;
    if (w != NULL) {
        for (i = 0; i < rows; ++i) {
            v[i] -= d * u[i];
            s += w[i] * v[i];
        }
    } else {
        for (i = 0; i < rows; ++i) {
            v[i] -= d * u[i];
            s += v[i] * v[i];
        }
    }
    return s;
}

/* q (rows x ncols, ld ldq) := an orthonormal basis of the columns of src
 * (ld lds), by Gram-Schmidt applied twice (each projection's update and the
 * next projection's dot product in one pass). */
subsfm_status sf_planar_orthonormal_columns(double *q, int ldq, const double *src, int lds, int rows,
                                         int ncols)
{
    int i, j, t;
    for (j = 0; j < ncols; ++j) {
        double *v = q + (size_t)j * ldq, n0 = 0.0, d = 0.0, n;
        for (i = 0; i < rows; ++i) {
            v[i] = src[i + (size_t)j * lds];
            n0 += v[i] * v[i];
        }
        if (j > 0) d = sf_dot(q, v, rows);
        n = n0; /* |v|^2 when there is nothing to project off */
        for (t = 0; t < 2 * j; ++t) { /* the projections off u_0 .. u_{j-1}, twice */
            const double *u = q + (size_t)(t % j) * ldq;
            const double *next = t + 1 < 2 * j ? q + (size_t)((t + 1) % j) * ldq : NULL;
            d = update_then_dot(v, d, u, next, rows);
            if (next == NULL) n = d;
        }
        n0 = sqrt(n0);
        n = sqrt(n);
        if (!(n > 1e-14 * n0) || !(n > 0.0)) return SUBSFM_ERR_DEGENERATE;
        for (i = 0; i < rows; ++i) v[i] /= n;
    }
    return SUBSFM_OK;
}

/* x := x - Q Q^T x for the rows-vector x and the orthonormal rows x nq Q. */
void sf_planar_project_off(double *x, const double *q, int ldq, int nq, int rows)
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
subsfm_status sf_planar_top_eigenvector3(double out[3], double g[9], sf_planar_ws *ws)
{
    double w[3];
    subsfm_status st = sf_sym_eig('V', 3, g, 3, w, ws->work, ws->lwork);
    if (st != SUBSFM_OK) return st;
    out[0] = g[6]; out[1] = g[7]; out[2] = g[8];
    return SUBSFM_OK;
}

/* Leading left singular vector of the n x 3 matrix y (ld ld): y c / |y c|
 * with c the top eigenvector of y^T y. */
subsfm_status sf_planar_leading_left_vector(double *out, const double *y, int n, int ld, sf_planar_ws *ws)
{
    double g[9], c[3], nrm;
    int i, j;
    subsfm_status st;
    for (i = 0; i < 3; ++i)
        for (j = 0; j < 3; ++j) g[i + 3 * j] = sf_dot(y + (size_t)i * ld, y + (size_t)j * ld, n);
    st = sf_planar_top_eigenvector3(c, g, ws);
    if (st != SUBSFM_OK) return st;
    for (i = 0; i < n; ++i) out[i] = c[0] * y[i] + c[1] * y[i + ld] + c[2] * y[i + 2 * (size_t)ld];
    nrm = sqrt(sf_dot(out, out, n));
    if (!(nrm > 0.0) || !isfinite(nrm)) return SUBSFM_ERR_DEGENERATE;
    for (i = 0; i < n; ++i) out[i] /= nrm;
    return SUBSFM_OK;
}

/* z := -z when sum(z) < 0 (depths positive). */
subsfm_status sf_planar_make_depths_positive(double *z, int np)
{
    double s = 0.0;
    int i;
    for (i = 0; i < np; ++i) s += z[i];
    if (!(s != 0.0) || !isfinite(s)) return SUBSFM_ERR_DEGENERATE;
    if (s < 0.0)
        for (i = 0; i < np; ++i) z[i] = -z[i];
    return SUBSFM_OK;
}

/* ---- the homogeneous systems ------------------------------------------------------
 * The systems (8)-(15) are never stacked: planar_structured.c forms their
 * normal equations as a diagonal minus low rank and finds the eigenvector of
 * the smallest eigenvalue (the null vector) without an np x np matrix.
 * Normal equations square the condition number, but what sets the error of
 * that eigenvector is sigma_max / sigma_2 of the stacked system (the smallest
 * is ~0), measured at about 2.5 for these projected systems: the noise-free
 * answers stay exact to ~1e-14. */

subsfm_status sf_planar_system_null_vector(sf_planar_ws *ws)
{
    return ws->solve != NULL ? ws->solve(ws->sol, &ws->sys) : sf_dlr_smallest(ws->sol, &ws->sys);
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
    for (j = 0; j < 2; ++j) sf_planar_flow_vector(ws->vecs + (size_t)j * n2, V + 3 * j, z, ws);
    if ((st = sf_planar_apply_h(ws, ws->vecs, 2)) != SUBSFM_OK) return st;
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
subsfm_status sf_planar_translations_for_basis(double A[6], const double V[6], const double *z,
                                            sf_planar_ws *ws)
{
    double U[4];
    subsfm_status st = u_for_basis(U, V, z, ws);
    return st != SUBSFM_OK ? st : v_times_u_inverse(A, V, U);
}

/* Documented sign rule of the output normal: unit, its largest-magnitude
 * component positive. */
void sf_planar_orient_normal(double n[3])
{
    int k, kmax = 0;
    double nn = sf_norm3(n);
    for (k = 1; k < 3; ++k)
        if (fabs(n[k]) > fabs(n[kmax])) kmax = k;
    if (n[kmax] < 0.0) nn = -nn;
    for (k = 0; k < 3; ++k) n[k] /= nn;
}


subsfm_status sf_planar_translations_for_normal(double A[6], const double *z, const double normal[3],
                                             sf_planar_ws *ws)
{
    double V[6], b[3];
    sf_planar_basis_around(V, V + 3, b, normal);
    return sf_planar_translations_for_basis(A, V, z, ws);
}

/* ---- the workspace of one planar solve -------------------------------------- */

void sf_planar_state_init(sf_planar_state *st, uint64_t seed)
{
    memset(st, 0, sizeof *st);
    st->initialised = 1;
    sf_rng_seed(&st->rng, seed);
}

void sf_planar_layout(sf_arena *a, int np, int method, int m, sf_planar_ws *ws)
{
    int n2 = 2 * np, r = n2 - 3, kmax = np, qmax = 18; /* (13): 15 columns and pi */
    size_t lw;
    if (method == SF_PLANAR_INTERSECTION) kmax = 3 * np;
    if ((method == SF_PLANAR_MULTIPLE_B || method == SF_PLANAR_HYBRID) && 10 * m > qmax) qmax = 10 * m;
    ws->np = np;
    ws->kmax = kmax;
    ws->solve = NULL;
    ws->structure_ready = 0;
    ws->qr = ws->qtau = NULL;
    /* Minimal LAPACK scratch (the unblocked paths are as fast at these sizes):
     * dormqr ncols, dgeqrf ncols, dgels mn + max(mn, nrhs), dsyev of 3 x 3. */
    lw = (size_t)max_i(max_i(n2 + 2, SF_PLANAR_VEC_COLS), 9);
    ws->lwork = lw;
    ws->s_full = sf_arena_doubles(a, (size_t)n2 * 2);
    ws->s_h = sf_arena_doubles(a, (size_t)n2 * 2);
    ws->qs = sf_arena_doubles(a, (size_t)r * 2);
    ws->bbuf = sf_arena_doubles(a, (size_t)12 * np);
    ws->rot = sf_arena_doubles(a, (size_t)n2);
    ws->vecs = sf_arena_doubles(a, (size_t)n2 * SF_PLANAR_VEC_COLS);
    ws->sol = sf_arena_doubles(a, (size_t)kmax + 3);
    ws->ls_a = sf_arena_doubles(a, (size_t)6 * r);
    ws->ls_b = sf_arena_doubles(a, (size_t)2 * r);
    ws->zkeep = sf_arena_doubles(a, (size_t)np);
    ws->zeta1 = sf_arena_doubles(a, (size_t)np);
    ws->w5 = sf_arena_doubles(a, (size_t)n2 * 5);
    ws->work = sf_arena_doubles(a, lw);
    sf_dlr_layout(a, kmax, qmax, &ws->sys);
}
