/* planar.c - translation/depth steps for planar motion (paper 000, section 3):
 * single b (6)-(9), multiple b (10)-(12), intersection (13)-(15), hybrid
 * (section 3.3) and a caller-known plane normal. See planar.h for the
 * notation and the re-derived equation (9). */
#include "planar.h"
#include "core/linalg.h"
#include <math.h>
#include <string.h>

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

/* out = Phi_v z (2np): the translational flow of v for inverse depths z, eq. (2). */
static void phi_vector(double *out, const double v[3], const double *z, const double *x0, int np)
{
    int p;
    for (p = 0; p < np; ++p) {
        out[p] = (-v[0] + v[2] * x0[2 * p]) * z[p];
        out[np + p] = (-v[1] + v[2] * x0[2 * p + 1]) * z[p];
    }
}

/* out (2np x np, leading dimension ld) = Phi_v, so that Phi_v z = phi_vector. */
static void phi_matrix(double *out, int ld, const double v[3], const double *x0, int np)
{
    int p, q;
    for (q = 0; q < np; ++q)
        for (p = 0; p < 2 * np; ++p) out[p + (size_t)q * ld] = 0.0;
    for (p = 0; p < np; ++p) {
        out[p + (size_t)p * ld] = -v[0] + v[2] * x0[2 * p];
        out[np + p + (size_t)p * ld] = -v[1] + v[2] * x0[2 * p + 1];
    }
}

/* The rotational flows Psi (2np x 3, leading dimension ld), eq. (2). */
static void psi_matrix(double *psi, int ld, const double *x0, int np)
{
    int p;
    for (p = 0; p < np; ++p) {
        double x = x0[2 * p], y = x0[2 * p + 1];
        psi[p] = -x * y;
        psi[p + ld] = 1.0 + x * x;
        psi[p + 2 * (size_t)ld] = -y;
        psi[np + p] = -(1.0 + y * y);
        psi[np + p + ld] = x * y;
        psi[np + p + 2 * (size_t)ld] = x;
    }
}

/* c (2np x ncols) := Q_psi^T c. Rows 3.. of the result are H c (H Psi = 0). */
static subsfm_status apply_h(sf_planar_ws *ws, double *c, int ncols)
{
    int n2 = 2 * ws->np;
    return sf_qr_apply('L', 'T', n2, ncols, 3, ws->psi, n2, ws->psi_tau, c, n2, ws->work, ws->lwork);
}

/* x := x - Qs Qs^T x for a vector x in H coordinates (the projector N_s^T N_s). */
static void project_out_s(const sf_planar_ws *ws, double *x)
{
    int r = 2 * ws->np - 3, i, j;
    for (j = 0; j < 2; ++j) {
        const double *q = ws->qs + (size_t)j * r;
        double d = 0.0;
        for (i = 0; i < r; ++i) d += q[i] * x[i];
        for (i = 0; i < r; ++i) x[i] -= d * q[i];
    }
}

static double dot_n(const double *a, const double *b, int n)
{
    double s = 0.0;
    int i;
    for (i = 0; i < n; ++i) s += a[i] * b[i];
    return s;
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

/* Leading left singular vector of the n x 3 matrix y (column-major, ld n):
 * y c / |y c| with c the top eigenvector of y^T y. */
static subsfm_status leading_left_vector(double *out, const double *y, int n, int ld, sf_planar_ws *ws)
{
    double g[9], c[3], nrm;
    int i, j;
    subsfm_status st;
    for (i = 0; i < 3; ++i)
        for (j = 0; j < 3; ++j) g[i + 3 * j] = dot_n(y + (size_t)i * ld, y + (size_t)j * ld, n);
    st = top_eigenvector3(c, g, ws);
    if (st != SUBSFM_OK) return st;
    for (i = 0; i < n; ++i) out[i] = c[0] * y[i] + c[1] * y[i + ld] + c[2] * y[i + 2 * (size_t)ld];
    nrm = sqrt(dot_n(out, out, n));
    if (!(nrm > 0.0) || !isfinite(nrm)) return SUBSFM_ERR_DEGENERATE;
    for (i = 0; i < n; ++i) out[i] /= nrm;
    return SUBSFM_OK;
}

/* ---- homogeneous least squares by accumulated QR -----------------------------
 * The systems (8)-(15) are stacked block by block into the triangular factor
 * of a QR decomposition, so that only k + (one block) rows are ever stored. */

typedef struct row_acc {
    double *a;
    int lda, k, rows;
} row_acc;

static void acc_start(row_acc *acc, sf_planar_ws *ws, int k)
{
    acc->a = ws->acc;
    acc->lda = ws->lda_acc;
    acc->k = k;
    acc->rows = 0;
}

/* The zeroed nb x k block that the next acc_commit appends (row pointer). */
static double *acc_block(row_acc *acc, int nb)
{
    int i, j;
    double *b = acc->a + acc->rows;
    for (j = 0; j < acc->k; ++j)
        for (i = 0; i < nb; ++i) b[i + (size_t)j * acc->lda] = 0.0;
    return b;
}

static subsfm_status acc_commit(row_acc *acc, int nb, sf_planar_ws *ws)
{
    int m = acc->rows + nb, i, j;
    subsfm_status st = sf_qr(m, acc->k, acc->a, acc->lda, ws->acc_tau, ws->work, ws->lwork);
    if (st != SUBSFM_OK) return st;
    for (j = 0; j < acc->k; ++j)
        for (i = j + 1; i < m; ++i) acc->a[i + (size_t)j * acc->lda] = 0.0;
    acc->rows = m < acc->k ? m : acc->k;
    return SUBSFM_OK;
}

/* Unit right singular vector of the smallest singular value of the k x k
 * factor (the null vector of the stacked system) into ws->sol; the
 * singular values into ws->sv. */
static subsfm_status acc_null_vector(row_acc *acc, sf_planar_ws *ws)
{
    int i, j, k = acc->k;
    subsfm_status st;
    for (j = 0; j < k; ++j)
        for (i = acc->rows; i < k; ++i) acc->a[i + (size_t)j * acc->lda] = 0.0;
    st = sf_svd('N', 'O', k, k, acc->a, acc->lda, ws->sv, NULL, 1, NULL, 1, ws->work, ws->lwork);
    if (st != SUBSFM_OK) return st;
    for (j = 0; j < k; ++j) ws->sol[j] = acc->a[(k - 1) + (size_t)j * acc->lda];
    /* A second null direction means the system does not determine the answer. */
    if (!(ws->sv[k - 2] > 1e-12 * ws->sv[0])) return SUBSFM_ERR_DEGENERATE;
    return SUBSFM_OK;
}

/* ---- U, A and signs ---------------------------------------------------------- */

/* A = V U^-1 (3x2 = 3x2 * 2x2^-1, column-major). */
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

/* Documented sign rule of the output normal: its largest-magnitude component
 * is positive. */
static void orient_normal(double n[3])
{
    int k, kmax = 0;
    double nn = sf_norm3(n);
    for (k = 1; k < 3; ++k)
        if (fabs(n[k]) > fabs(n[kmax])) kmax = k;
    if (n[kmax] < 0.0) nn = -nn;
    for (k = 0; k < 3; ++k) n[k] /= nn;
}

static double sum_n(const double *v, int n)
{
    double s = 0.0;
    int i;
    for (i = 0; i < n; ++i) s += v[i];
    return s;
}

/* ---- the steps ------------------------------------------------------------------ */

/* Re-solve (5) with every V^i fixed: H Phi(z) V^i = S U^i for z and all U^i
 * (homogeneous, unknowns [z; U^1; ...; U^mv]). z into ws->sol[0..np),
 * U^i (2x2 column-major) into U[4i..4i+4). */
static subsfm_status solve_with_fixed_v(double *U, const double *Vs, int mv, sf_planar_ws *ws)
{
    int np = ws->np, n2 = 2 * np, r = n2 - 3, i, j, q, p;
    row_acc acc;
    subsfm_status st;
    acc_start(&acc, ws, np + 4 * mv);
    for (i = 0; i < mv; ++i)
        for (j = 0; j < 2; ++j) {
            double *blk;
            phi_matrix(ws->cbuf, n2, Vs + 6 * i + 3 * j, ws->x0, np);
            if ((st = apply_h(ws, ws->cbuf, np)) != SUBSFM_OK) return st;
            blk = acc_block(&acc, r);
            for (q = 0; q < np; ++q)
                memcpy(blk + (size_t)q * acc.lda, ws->cbuf + 3 + (size_t)q * n2, (size_t)r * sizeof(double));
            for (q = 0; q < 2; ++q)
                for (p = 0; p < r; ++p)
                    blk[p + (size_t)(np + 4 * i + 2 * j + q) * acc.lda] = -ws->s_h[3 + p + (size_t)q * n2];
            if ((st = acc_commit(&acc, r, ws)) != SUBSFM_OK) return st;
        }
    if ((st = acc_null_vector(&acc, ws)) != SUBSFM_OK) return st;
    memcpy(U, ws->sol + np, (size_t)(4 * mv) * sizeof(double));
    return SUBSFM_OK;
}

/* z := sign * z and U := sign * U so that sum(z) > 0. */
static subsfm_status make_depths_positive(double *z, double *U, int nu, int np)
{
    double s = sum_n(z, np);
    int i;
    if (!(s != 0.0) || !isfinite(s)) return SUBSFM_ERR_DEGENERATE;
    if (s < 0.0) {
        for (i = 0; i < np; ++i) z[i] = -z[i];
        for (i = 0; i < nu; ++i) U[i] = -U[i];
    }
    return SUBSFM_OK;
}

/* Rows np+3.. of Q_b^T [Phi_a1 | Phi_a2 | S_full], Q_b from the QR of
 * [Psi | Phi_b]: the blocks N_b H_a1, N_b H_a2 and N_b S of (8)-(10), left in
 * ws->cbuf (leading dimension 2np, row offset np+3, np-3 rows). */
static subsfm_status annihilate_b(const double a1[3], const double a2[3], const double b[3],
                                  sf_planar_ws *ws)
{
    int np = ws->np, n2 = 2 * np;
    subsfm_status st;
    psi_matrix(ws->bq, n2, ws->x0, np);
    phi_matrix(ws->bq + 3 * (size_t)n2, n2, b, ws->x0, np);
    if ((st = sf_qr(n2, np + 3, ws->bq, n2, ws->bq_tau, ws->work, ws->lwork)) != SUBSFM_OK) return st;
    phi_matrix(ws->cbuf, n2, a1, ws->x0, np);
    phi_matrix(ws->cbuf + (size_t)np * n2, n2, a2, ws->x0, np);
    memcpy(ws->cbuf + (size_t)2 * np * n2, ws->s_full, (size_t)2 * n2 * sizeof(double));
    return sf_qr_apply('L', 'T', n2, 2 * np + 2, np + 3, ws->bq, n2, ws->bq_tau, ws->cbuf, n2,
                       ws->work, ws->lwork);
}

/* Single b, paper 000 (6)-(9) generalised to any b: returns z (ws->sol), V,
 * U and v1^2 + v2^2. */
static subsfm_status single_b(double V[6], double U[4], double *vsq, const double bin[3], sf_planar_ws *ws)
{
    int np = ws->np, n2 = 2 * np, r = n2 - 3, nr = np - 3, k = np + 4, i, q;
    double a1[3], a2[3], b[3], *zeta1 = ws->vecs + 23 * (size_t)n2, *g, *hv = ws->vecs, *gv, vtv, nz, lam, v1, v2;
    double *Uv;
    row_acc acc;
    subsfm_status st;
    basis_around(a1, a2, b, bin);
    if ((st = annihilate_b(a1, a2, b, ws)) != SUBSFM_OK) return st;
    /* G of (8): [N_b H_a1, -N_b S, 0; N_b H_a2, 0, -N_b S] [z; U1; U2] = 0. */
    acc_start(&acc, ws, k);
    g = acc_block(&acc, 2 * nr);
    for (q = 0; q < np; ++q)
        for (i = 0; i < nr; ++i) {
            g[i + (size_t)q * acc.lda] = ws->cbuf[np + 3 + i + (size_t)q * n2];
            g[nr + i + (size_t)q * acc.lda] = ws->cbuf[np + 3 + i + (size_t)(np + q) * n2];
        }
    for (q = 0; q < 2; ++q)
        for (i = 0; i < nr; ++i) {
            double s = ws->cbuf[np + 3 + i + (size_t)(2 * np + q) * n2];
            g[i + (size_t)(np + q) * acc.lda] = -s;
            g[nr + i + (size_t)(np + 2 + q) * acc.lda] = -s;
        }
    /* [zeta1; 0; 0] with zeta1 = b . (x, y, 1) is an exact null vector of G
     * for any data: project it out with the Householder reflector P0 that
     * maps it to e_0 (rather than rely on the order of singular vectors). */
    for (i = 0; i < np; ++i) zeta1[i] = b[0] * ws->x0[2 * i] + b[1] * ws->x0[2 * i + 1] + b[2];
    nz = sqrt(dot_n(zeta1, zeta1, np));
    if (!(nz > 0.0)) return SUBSFM_ERR_DEGENERATE;
    gv = ws->vecs + (size_t)n2; /* v of the reflector: np entries (zero beyond) */
    for (i = 0; i < np; ++i) gv[i] = zeta1[i] / nz;
    gv[0] += gv[0] >= 0.0 ? 1.0 : -1.0;
    vtv = dot_n(gv, gv, np);
    {
        double *gw = ws->vecs + 2 * (size_t)n2; /* G v, 2nr rows */
        for (i = 0; i < 2 * nr; ++i) {
            double s = 0.0;
            for (q = 0; q < np; ++q) s += g[i + (size_t)q * acc.lda] * gv[q];
            gw[i] = s * 2.0 / vtv;
        }
        for (q = 0; q < np; ++q)
            for (i = 0; i < 2 * nr; ++i) g[i + (size_t)q * acc.lda] -= gw[i] * gv[q];
    }
    /* The null vector of G P0 restricted to columns 1..k-1. */
    acc.a = ws->acc + acc.lda;
    acc.k = k - 1;
    if ((st = acc_commit(&acc, 2 * nr, ws)) != SUBSFM_OK) return st;
    if ((st = acc_null_vector(&acc, ws)) != SUBSFM_OK) return st;
    {
        /* s = P0 [0; y]: y in sol[0..k-1) */
        double *s = ws->vecs + 3 * (size_t)n2, d = 0.0;
        s[0] = 0.0;
        for (i = 1; i < k; ++i) s[i] = ws->sol[i - 1];
        for (i = 1; i < np; ++i) d += gv[i] * s[i];
        for (i = 0; i < np; ++i) s[i] -= 2.0 * d / vtv * gv[i];
        memcpy(ws->sol, s, (size_t)k * sizeof(double));
    }
    /* lambda, v1, v2 from (9) with z = lambda zeta1 + zeta2: the bilinear
     * terms lambda v_j H_b zeta1 vanish under the projector that removes
     * w = H_b zeta1. Columns of hv (H coordinates after apply_h):
     * H_a1 zeta1, H_a2 zeta1, H_b zeta1, H_b zeta2, H_a1 zeta2, H_a2 zeta2. */
    Uv = ws->sol + np;
    phi_vector(hv, a1, zeta1, ws->x0, np);
    phi_vector(hv + n2, a2, zeta1, ws->x0, np);
    phi_vector(hv + 2 * (size_t)n2, b, zeta1, ws->x0, np);
    phi_vector(hv + 3 * (size_t)n2, b, ws->sol, ws->x0, np);
    phi_vector(hv + 4 * (size_t)n2, a1, ws->sol, ws->x0, np);
    phi_vector(hv + 5 * (size_t)n2, a2, ws->sol, ws->x0, np);
    if ((st = apply_h(ws, hv, 6)) != SUBSFM_OK) return st;
    {
        const double *w = hv + 2 * (size_t)n2 + 3, *sh = ws->s_h + 3;
        double ww = dot_n(w, w, r);
        int j;
        if (!(ww > 0.0)) return SUBSFM_ERR_DEGENERATE;
        for (i = 0; i < 2 * r * 3; ++i) ws->ls_a[i] = 0.0;
        for (j = 0; j < 2; ++j) {
            double *ca = ws->ls_a + (size_t)j * r, *cv = ws->ls_a + (size_t)(1 + j) * 2 * r + (size_t)j * r;
            double *rb = ws->ls_b + (size_t)j * r;
            const double *haz1 = hv + (size_t)j * n2 + 3, *hbz2 = hv + 3 * (size_t)n2 + 3;
            const double *haz2 = hv + (size_t)(4 + j) * n2 + 3;
            double d1, d2, d3;
            for (i = 0; i < r; ++i) {
                ca[i] = haz1[i];
                cv[i] = hbz2[i];
                rb[i] = sh[i] * Uv[2 * j] + sh[i + n2] * Uv[2 * j + 1] - haz2[i];
            }
            d1 = dot_n(w, ca, r) / ww; d2 = dot_n(w, cv, r) / ww; d3 = dot_n(w, rb, r) / ww;
            for (i = 0; i < r; ++i) { ca[i] -= d1 * w[i]; cv[i] -= d2 * w[i]; rb[i] -= d3 * w[i]; }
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
    /* Re-solve (9) given v1, v2 for z and U. */
    if ((st = solve_with_fixed_v(U, V, 1, ws)) != SUBSFM_OK) return st;
    return make_depths_positive(ws->sol, U, 4, np);
}

/* m b's on a cone of angle alpha around n, at equally spaced azimuths from a
 * random phase (the paper draws them at random; equal spacing keeps them
 * apart, which the paper asks for). */
static void cone_of_b(double *bs, int m, double alpha, const double n[3], sf_rng *rng)
{
    double e1[3], e2[3], nn[3], phase = two_pi * sf_rng_uniform(rng);
    int i, k;
    basis_around(e1, e2, nn, n);
    for (i = 0; i < m; ++i) {
        double ph = phase + two_pi * i / m;
        for (k = 0; k < 3; ++k)
            bs[3 * i + k] = cos(alpha) * nn[k] + sin(alpha) * (cos(ph) * e1[k] + sin(ph) * e2[k]);
    }
}

/* Multiple b, Algorithm 2 step 3: z from (10), v^i from (11), z and U^i
 * re-solved with the V^i, normal from the SVD of Pi, A from (12). */
static subsfm_status multiple_b(double A[6], double normal[3], const double *bs, int m, sf_planar_ws *ws)
{
    int np = ws->np, n2 = 2 * np, r = n2 - 3, nr = np - 3, i, j, q, p;
    double Vs[6 * SF_PLANAR_MAX_B], Us[4 * SF_PLANAR_MAX_B], basis[9 * SF_PLANAR_MAX_B], g[9];
    row_acc acc;
    subsfm_status st;
    acc_start(&acc, ws, np + 4 * m);
    for (i = 0; i < m; ++i) {
        double *a1 = basis + 9 * i, *a2 = a1 + 3, *b = a1 + 6, *blk;
        basis_around(a1, a2, b, bs + 3 * i);
        if ((st = annihilate_b(a1, a2, b, ws)) != SUBSFM_OK) return st;
        blk = acc_block(&acc, 2 * nr);
        for (j = 0; j < 2; ++j) {
            for (q = 0; q < np; ++q)
                for (p = 0; p < nr; ++p)
                    blk[j * nr + p + (size_t)q * acc.lda] = ws->cbuf[np + 3 + p + (size_t)(j * np + q) * n2];
            for (q = 0; q < 2; ++q)
                for (p = 0; p < nr; ++p)
                    blk[j * nr + p + (size_t)(np + 4 * i + 2 * j + q) * acc.lda] =
                        -ws->cbuf[np + 3 + p + (size_t)(2 * np + q) * n2];
        }
        if ((st = acc_commit(&acc, 2 * nr, ws)) != SUBSFM_OK) return st;
    }
    if ((st = acc_null_vector(&acc, ws)) != SUBSFM_OK) return st;
    memcpy(Us, ws->sol + np, (size_t)(4 * m) * sizeof(double));
    /* (11): H_b z v_j = S U_j - H_aj z, one scalar least squares each. */
    for (i = 0; i < m; ++i)
        for (j = 0; j < 3; ++j)
            phi_vector(ws->vecs + (size_t)(3 * i + j) * n2, basis + 9 * i + 3 * ((j + 2) % 3), ws->sol,
                       ws->x0, np);
    if ((st = apply_h(ws, ws->vecs, 3 * m)) != SUBSFM_OK) return st;
    for (i = 0; i < m; ++i) {
        const double *hb = ws->vecs + (size_t)(3 * i) * n2 + 3, *sh = ws->s_h + 3;
        double hh = dot_n(hb, hb, r);
        if (!(hh > 0.0)) return SUBSFM_ERR_DEGENERATE;
        for (j = 0; j < 2; ++j) {
            const double *ha = ws->vecs + (size_t)(3 * i + 1 + j) * n2 + 3;
            const double *u = Us + 4 * i + 2 * j;
            double num = 0.0, v;
            for (p = 0; p < r; ++p) num += hb[p] * (sh[p] * u[0] + sh[p + n2] * u[1] - ha[p]);
            v = num / hh;
            if (!isfinite(v)) return SUBSFM_ERR_DEGENERATE;
            for (q = 0; q < 3; ++q) Vs[6 * i + 3 * j + q] = basis[9 * i + 3 * j + q] + v * basis[9 * i + 6 + q];
        }
    }
    /* Improve z and U^i given the V^i. */
    if ((st = solve_with_fixed_v(Us, Vs, m, ws)) != SUBSFM_OK) return st;
    if ((st = make_depths_positive(ws->sol, Us, 4 * m, np)) != SUBSFM_OK) return st;
    /* Normal: leading left singular vector of Pi = [pi^1 ... pi^m], each pi^i
     * normalised (a departure: the printed Pi weights a b by |pi^i|, which
     * grows as b leaves the normal). Column signs do not matter: Pi Pi^T. */
    for (q = 0; q < 9; ++q) g[q] = 0.0;
    for (i = 0; i < m; ++i) {
        double pi[3], n;
        sf_cross3(pi, Vs + 6 * i, Vs + 6 * i + 3);
        n = sf_norm3(pi);
        if (!(n > 0.0)) return SUBSFM_ERR_DEGENERATE;
        for (q = 0; q < 3; ++q)
            for (p = 0; p < 3; ++p) g[q + 3 * p] += pi[q] * pi[p] / (n * n);
    }
    if ((st = top_eigenvector3(normal, g, ws)) != SUBSFM_OK) return st;
    /* (12): A = (1/m) sum V^i (U^i)^-1. */
    for (q = 0; q < 6; ++q) A[q] = 0.0;
    for (i = 0; i < m; ++i) {
        double Ai[6];
        if ((st = v_times_u_inverse(Ai, Vs + 6 * i, Us + 4 * i)) != SUBSFM_OK) return st;
        for (q = 0; q < 6; ++q) A[q] += Ai[q] / m;
    }
    return SUBSFM_OK;
}

/* Orthonormal basis qs of S in H coordinates (Gram-Schmidt of 2 columns). */
static subsfm_status orthonormal_s(sf_planar_ws *ws)
{
    int n2 = 2 * ws->np, r = n2 - 3, i, j;
    for (j = 0; j < 2; ++j) {
        double *q = ws->qs + (size_t)j * r, n;
        memcpy(q, ws->s_h + 3 + (size_t)j * n2, (size_t)r * sizeof(double));
        if (j == 1) {
            double d = dot_n(ws->qs, q, r);
            for (i = 0; i < r; ++i) q[i] -= d * ws->qs[i];
        }
        n = sqrt(dot_n(q, q, r));
        if (!(n > 0.0)) return SUBSFM_ERR_DEGENERATE;
        for (i = 0; i < r; ++i) q[i] /= n;
    }
    return SUBSFM_OK;
}

/* H itself ((2np-3) x 2np) in ws->cbuf rows 3.., leading dimension 2np:
 * only the intersection algorithm, whose systems (13) and (15) are written
 * in H_x, H_y and H_z, forms it. */
static subsfm_status form_h(sf_planar_ws *ws)
{
    int n2 = 2 * ws->np, i, j;
    for (j = 0; j < n2; ++j)
        for (i = 0; i < n2; ++i) ws->cbuf[i + (size_t)j * n2] = i == j ? 1.0 : 0.0;
    return apply_h(ws, ws->cbuf, n2);
}

/* Column q of H_w for w = 0 (x), 1 (y), 2 (z: H_x diag(x) + H_y diag(y)),
 * from the formed H. */
static void h_column(double *out, const sf_planar_ws *ws, int w, int q)
{
    int np = ws->np, n2 = 2 * np, r = n2 - 3, i;
    const double *hx = ws->cbuf + 3 + (size_t)q * n2, *hy = ws->cbuf + 3 + (size_t)(np + q) * n2;
    double x = ws->x0[2 * q], y = ws->x0[2 * q + 1];
    for (i = 0; i < r; ++i) out[i] = w == 0 ? hx[i] : w == 1 ? hy[i] : x * hx[i] + y * hy[i];
}

/* (15): [H_x -H_y 0 S 0; H_x 0 H_z 0 S][Y_x; Y_y; Y_z; U1; U2] = 0, then z as
 * the leading left singular vector of [Y_x Y_y Y_z] (into ws->sol[0..np)).
 * When a component of pi is zero the null space has two dimensions; every
 * vector in it still gives [Y_x Y_y Y_z] of rank one along z. */
static subsfm_status intersection_depths(sf_planar_ws *ws)
{
    int np = ws->np, n2 = 2 * np, r = n2 - 3, q, p, j;
    row_acc acc;
    subsfm_status st;
    double *y;
    acc_start(&acc, ws, 3 * np + 4);
    for (j = 0; j < 2; ++j) {
        double *blk = acc_block(&acc, r);
        for (q = 0; q < np; ++q) {
            h_column(blk + (size_t)q * acc.lda, ws, 0, q);
            h_column(blk + (size_t)((1 + j) * np + q) * acc.lda, ws, 1 + j, q);
            if (j == 0)
                for (p = 0; p < r; ++p) blk[p + (size_t)(np + q) * acc.lda] *= -1.0;
        }
        for (q = 0; q < 2; ++q)
            for (p = 0; p < r; ++p) blk[p + (size_t)(3 * np + 2 * j + q) * acc.lda] = ws->s_h[3 + p + (size_t)q * n2];
        if ((st = acc_commit(&acc, r, ws)) != SUBSFM_OK) return st;
    }
    st = acc_null_vector(&acc, ws);
    if (st != SUBSFM_OK && st != SUBSFM_ERR_DEGENERATE) return st;
    y = ws->vecs;
    memcpy(y, ws->sol, (size_t)(3 * np) * sizeof(double));
    if ((st = leading_left_vector(ws->sol, y, np, np, ws)) != SUBSFM_OK) return st;
    return make_depths_positive(ws->sol, NULL, 0, np);
}

/* Given z (ws->sol[0..np)): B from the leading left singular vector of
 * I = [N_s H_x z, N_s H_y z, -N_s H_z z], then z and pi from (13) given B,
 * as the null vector of [N_s H_w, -B e_w^T] stacked over w = x, y, z (with
 * N_s^T N_s, the projector that removes S, standing for N_s). The new z
 * replaces ws->sol[0..np); pi goes to normal. */
static subsfm_status intersection_normal(double normal[3], sf_planar_ws *ws)
{
    int np = ws->np, n2 = 2 * np, r = n2 - 3, q, p, w;
    double *icol = ws->vecs, *bt = ws->vecs + 3 * (size_t)r, nn;
    row_acc acc;
    subsfm_status st;
    for (w = 0; w < 3; ++w) {
        double *c = icol + (size_t)w * r;
        for (p = 0; p < r; ++p) c[p] = 0.0;
        for (q = 0; q < np; ++q) {
            double *hc = ws->ls_a; /* one column of H_w */
            h_column(hc, ws, w, q);
            for (p = 0; p < r; ++p) c[p] += hc[p] * ws->sol[q];
        }
        if (w == 2)
            for (p = 0; p < r; ++p) c[p] = -c[p];
        project_out_s(ws, c);
    }
    if ((st = leading_left_vector(bt, icol, r, r, ws)) != SUBSFM_OK) return st;
    acc_start(&acc, ws, np + 3);
    for (w = 0; w < 3; ++w) {
        double *blk = acc_block(&acc, r);
        for (q = 0; q < np; ++q) {
            double *c = blk + (size_t)q * acc.lda;
            h_column(c, ws, w, q);
            if (w == 2)
                for (p = 0; p < r; ++p) c[p] = -c[p];
            project_out_s(ws, c);
        }
        for (p = 0; p < r; ++p) blk[p + (size_t)(np + w) * acc.lda] = -bt[p];
        if ((st = acc_commit(&acc, r, ws)) != SUBSFM_OK) return st;
    }
    if ((st = acc_null_vector(&acc, ws)) != SUBSFM_OK) return st;
    for (q = 0; q < 3; ++q) normal[q] = ws->sol[np + q];
    nn = sf_norm3(normal);
    if (!(nn > 0.0) || !isfinite(nn)) return SUBSFM_ERR_DEGENERATE;
    for (q = 0; q < 3; ++q) normal[q] /= nn;
    return make_depths_positive(ws->sol, NULL, 0, np);
}

/* U from (5) given z and the normal: V spans the plane, U = S^+ [H_V1 z, H_V2 z];
 * A = V U^-1. */
static subsfm_status translations_from_normal(double A[6], const double *z, const double normal[3],
                                              sf_planar_ws *ws)
{
    int np = ws->np, n2 = 2 * np, r = n2 - 3, j, p;
    double V[6], b[3], U[4];
    subsfm_status st;
    basis_around(V, V + 3, b, normal);
    for (j = 0; j < 2; ++j) phi_vector(ws->vecs + (size_t)j * n2, V + 3 * j, z, ws->x0, np);
    if ((st = apply_h(ws, ws->vecs, 2)) != SUBSFM_OK) return st;
    for (j = 0; j < 2; ++j)
        for (p = 0; p < r; ++p) {
            ws->ls_a[p + (size_t)j * r] = ws->s_h[3 + p + (size_t)j * n2];
            ws->ls_b[p + (size_t)j * r] = ws->vecs[3 + p + (size_t)j * n2];
        }
    if ((st = sf_lstsq(r, 2, 2, ws->ls_a, r, ws->ls_b, r, ws->work, ws->lwork)) != SUBSFM_OK)
        return st == SUBSFM_ERR_RANK_DEFICIENT ? SUBSFM_ERR_DEGENERATE : st;
    U[0] = ws->ls_b[0]; U[1] = ws->ls_b[1]; U[2] = ws->ls_b[r]; U[3] = ws->ls_b[r + 1];
    return v_times_u_inverse(A, V, U);
}

/* The initial normal of Algorithm 2 step 1(c): the single-b solution along
 * X, Y or Z with the smallest v1^2 + v2^2. Leaves that solution's z in
 * ws->sol, and its A and normal in the outputs. */
static subsfm_status best_axis_single_b(double A[6], double normal[3], double *z_best, sf_planar_ws *ws)
{
    double best = HUGE_VAL;
    int axis, found = 0;
    subsfm_status last = SUBSFM_ERR_DEGENERATE;
    for (axis = 0; axis < 3; ++axis) {
        double b[3] = { 0.0, 0.0, 0.0 }, V[6], U[4], vsq, Ab[6];
        subsfm_status st;
        b[axis] = 1.0;
        st = single_b(V, U, &vsq, b, ws);
        if (st == SUBSFM_OK) st = v_times_u_inverse(Ab, V, U);
        if (st != SUBSFM_OK) {
            if (st != SUBSFM_ERR_DEGENERATE) return st;
            last = st;
            continue;
        }
        if (vsq < best) {
            best = vsq;
            memcpy(A, Ab, sizeof Ab);
            sf_cross3(normal, V, V + 3);
            memcpy(z_best, ws->sol, (size_t)ws->np * sizeof(double));
            found = 1;
        }
    }
    if (!found) return last;
    memcpy(ws->sol, z_best, (size_t)ws->np * sizeof(double));
    return SUBSFM_OK;
}

void sf_planar_state_init(sf_planar_state *st, uint64_t seed)
{
    st->normal[0] = st->normal[1] = st->normal[2] = 0.0;
    st->have_normal = 0;
    sf_rng_seed(&st->rng, seed);
}

void sf_planar_layout(sf_arena *a, int np, const sf_planar_params *p, sf_planar_ws *ws)
{
    int n2 = 2 * np, r = n2 - 3, m = p->m > 1 ? p->m : 1, kmax;
    size_t lw;
    kmax = max_i(np + 4, np + 4 * m);
    if (p->method == SF_PLANAR_INTERSECTION) kmax = max_i(kmax, 3 * np + 4);
    ws->np = np;
    ws->kmax = kmax;
    ws->lda_acc = kmax + r;
    /* Minimal LAPACK scratch (unblocked code paths are as fast at these sizes):
     * dormqr needs ncols, dgeqrf ncols, dgesvd 5k, dgels mn + max(mn, nrhs), dsyev 8. */
    lw = (size_t)max_i(max_i(n2 + 2, 3 * SF_PLANAR_MAX_B), max_i(5 * kmax, np + 3));
    ws->lwork = lw;
    ws->psi = sf_arena_doubles(a, (size_t)n2 * 3);
    ws->psi_tau = sf_arena_doubles(a, 3);
    ws->s_full = sf_arena_doubles(a, (size_t)n2 * 2);
    ws->s_h = sf_arena_doubles(a, (size_t)n2 * 2);
    ws->qs = sf_arena_doubles(a, (size_t)r * 2);
    ws->bq = sf_arena_doubles(a, (size_t)n2 * (np + 3));
    ws->bq_tau = sf_arena_doubles(a, (size_t)np + 3);
    ws->cbuf = sf_arena_doubles(a, (size_t)n2 * (size_t)max_i(2 * np + 2, n2));
    ws->vecs = sf_arena_doubles(a, (size_t)n2 * (3 * SF_PLANAR_MAX_B));
    ws->acc = sf_arena_doubles(a, (size_t)ws->lda_acc * kmax);
    ws->acc_tau = sf_arena_doubles(a, (size_t)kmax);
    ws->sol = sf_arena_doubles(a, (size_t)kmax);
    ws->sv = sf_arena_doubles(a, (size_t)kmax);
    ws->ls_a = sf_arena_doubles(a, (size_t)2 * r * 3);
    ws->ls_b = sf_arena_doubles(a, (size_t)2 * r);
    ws->zbest = sf_arena_doubles(a, (size_t)np);
    ws->work = sf_arena_doubles(a, lw);
}

subsfm_status sf_planar_step(double *z, double A[6], double normal[3], const double *x0, int np,
                             const double *S_full, const sf_planar_params *p, sf_planar_state *st,
                             sf_planar_ws *ws)
{
    int n2 = 2 * np, m = p->m;
    double An[6], nrm[3];
    subsfm_status s;
    if (np < SF_PLANAR_MIN_POINTS || np != ws->np || m < 1 || m > SF_PLANAR_MAX_B) return SUBSFM_ERR_INTERNAL;
    ws->x0 = x0;
    memcpy(ws->s_full, S_full, (size_t)n2 * 2 * sizeof(double));
    psi_matrix(ws->psi, n2, x0, np);
    if ((s = sf_qr(n2, 3, ws->psi, n2, ws->psi_tau, ws->work, ws->lwork)) != SUBSFM_OK) return s;
    memcpy(ws->s_h, S_full, (size_t)n2 * 2 * sizeof(double));
    if ((s = apply_h(ws, ws->s_h, 2)) != SUBSFM_OK) return s;
    if ((s = orthonormal_s(ws)) != SUBSFM_OK) return s;

    switch (p->method) {
    case SF_PLANAR_KNOWN_NORMAL: {
        double V[6], b[3], U[4];
        basis_around(V, V + 3, b, p->known_normal);
        if ((s = solve_with_fixed_v(U, V, 1, ws)) != SUBSFM_OK) return s;
        if ((s = make_depths_positive(ws->sol, U, 4, np)) != SUBSFM_OK) return s;
        if ((s = v_times_u_inverse(An, V, U)) != SUBSFM_OK) return s;
        memcpy(nrm, b, sizeof nrm);
        break;
    }
    case SF_PLANAR_SINGLE_B:
        if (!st->have_normal) {
            if ((s = best_axis_single_b(An, nrm, ws->zbest, ws)) != SUBSFM_OK) return s;
        } else {
            double V[6], U[4], vsq;
            if ((s = single_b(V, U, &vsq, st->normal, ws)) != SUBSFM_OK) return s;
            if ((s = v_times_u_inverse(An, V, U)) != SUBSFM_OK) return s;
            sf_cross3(nrm, V, V + 3);
        }
        break;
    case SF_PLANAR_MULTIPLE_B:
    case SF_PLANAR_HYBRID: {
        double bs[3 * SF_PLANAR_MAX_B];
        if (!st->have_normal) {
            if ((s = best_axis_single_b(An, nrm, ws->zbest, ws)) != SUBSFM_OK) return s;
            memcpy(st->normal, nrm, sizeof nrm);
            st->have_normal = 1;
        }
        cone_of_b(bs, m, p->alpha, st->normal, &st->rng);
        if ((s = multiple_b(An, nrm, bs, m, ws)) != SUBSFM_OK) return s;
        if (p->method == SF_PLANAR_HYBRID) {
            /* Section 3.3: keep the depths of (10); normal and T from (13). */
            memcpy(ws->zbest, ws->sol, (size_t)np * sizeof(double));
            if ((s = form_h(ws)) != SUBSFM_OK) return s;
            if ((s = intersection_normal(nrm, ws)) != SUBSFM_OK) return s;
            memcpy(ws->sol, ws->zbest, (size_t)np * sizeof(double));
            if ((s = translations_from_normal(An, ws->sol, nrm, ws)) != SUBSFM_OK) return s;
        }
        break;
    }
    case SF_PLANAR_INTERSECTION:
        if ((s = form_h(ws)) != SUBSFM_OK) return s;
        if ((s = intersection_depths(ws)) != SUBSFM_OK) return s;
        if ((s = intersection_normal(nrm, ws)) != SUBSFM_OK) return s;
        if ((s = translations_from_normal(An, ws->sol, nrm, ws)) != SUBSFM_OK) return s;
        break;
    default:
        return SUBSFM_ERR_INTERNAL;
    }
    if (!sf_all_finite(ws->sol, (size_t)np) || !sf_all_finite(An, 6) || !sf_all_finite(nrm, 3) ||
        !(sf_norm3(nrm) > 0.0))
        return SUBSFM_ERR_DEGENERATE;
    memcpy(st->normal, nrm, sizeof nrm);
    st->have_normal = 1;
    orient_normal(nrm);
    memcpy(z, ws->sol, (size_t)np * sizeof(double));
    memcpy(A, An, sizeof An);
    memcpy(normal, nrm, sizeof nrm);
    return SUBSFM_OK;
}
