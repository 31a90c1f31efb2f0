/* planar_structured.c - the planar systems of paper 000 section 3 as diagonal
 * minus low rank, and their smallest eigenvector by Woodbury inverse iteration
 * or the secular equation (see planar_structured.h). No matrix of the size of
 * the unknowns is formed: O(k (c + e)) memory, O(k (c + e)^2) time. */
#include "planar.h"
#include "core/linalg.h"
#include "core/kernels.h"
#include <math.h>
#include <string.h>

/* Inverse-iteration budget and tolerance of the dense path (planar.c before
 * the structured systems): 60 steps, squared change below 1e-28. */
#define DLR_INVERSE_STEPS 60
#define DLR_SETTLED 1e-28
/* D_p at or below this fraction of max D: a coordinate the system does not
 * observe (its row of K is zero too); left out of the secular equation. */
#define DLR_UNOBSERVED 1e-28
/* Systems of at most this many unknowns may be solved with G itself formed
 * (in the capacitance's slot, s->dense_max) when that is cheaper: the
 * plain-loop Cholesky's limit (SF_SMALL_CHOLESKY). */
#define DLR_DENSE_MAX 64
/* Solves again after leaving out barely observed coordinates (sf_dlr_smallest):
 * after one, none is left that the test could find; the bound is a guard. */
#define DLR_RESCUES 2

void sf_dlr_layout(sf_arena *a, int kmax, int qmax, sf_dlr *s)
{
    const size_t n = (size_t)kmax + 3, q1 = (size_t)qmax + 1;
    size_t lw = 0, lw3 = 0;
    int *ov = &a->overflow;
    if (sf_sym_eig_lwork('V', qmax + 1, &lw) != SUBSFM_OK || sf_sym_eig_lwork('V', 3, &lw3) != SUBSFM_OK)
        *ov = 1;
    if (lw3 > lw) lw = lw3;
    memset(s, 0, sizeof *s);
    s->kmax = kmax;
    s->qmax = qmax;
    s->d = sf_arena_doubles(a, (size_t)kmax);
    s->K = sf_arena_doubles(a, sf_size_mul((size_t)kmax, (size_t)qmax, ov));
    s->start = sf_arena_doubles(a, n);
    s->dh = sf_arena_doubles(a, (size_t)kmax);
    s->w = sf_arena_doubles(a, n);
    s->prev = sf_arena_doubles(a, n);
    /* the dense path pays for k up to about q: room for G of qmax + 3 unknowns */
    s->dense_max = kmax + 3 < qmax + 3 ? kmax + 3 : qmax + 3;
    if (s->dense_max > DLR_DENSE_MAX) s->dense_max = DLR_DENSE_MAX;
    s->C = sf_arena_doubles(a, (size_t)(s->dense_max > qmax ? s->dense_max : qmax) *
                                   (size_t)(s->dense_max > qmax ? s->dense_max : qmax));
    s->M = sf_arena_doubles(a, q1 * q1);
    s->ev = sf_arena_doubles(a, q1);
    s->kp = sf_arena_doubles(a, q1);
    s->work = sf_arena_doubles(a, lw);
    s->lwork = lw;
}

/* ---- the solver ------------------------------------------------------------------ */

/* The largest diagonal entry of G: max(D_p - |J_p|^2, 1 if e > 0). */
static double largest_diagonal(const sf_dlr *s)
{
    double dmax = s->e > 0 ? 1.0 : 0.0;
    int p, j;
    for (p = 0; p < s->k; ++p) {
        double g = s->d[p];
        for (j = 0; j < s->c; ++j) g -= s->K[p + (size_t)j * s->k] * s->K[p + (size_t)j * s->k];
        if (g > dmax || !isfinite(g)) dmax = g;
    }
    return dmax;
}

/* K := Y = (D + shift)^-1/2 [J, F / sqrt(1 + shift)], dh = (D + shift)^-1/2,
 * and the Cholesky factor of the capacitance C = I - Y^T Y (positive definite
 * when G + shift is). Returns 1 when K was scaled, *chol 1 when C factored. */
static int woodbury_factor(sf_dlr *s, double shift, int *chol)
{
    const int k = s->k, q = s->c + s->e;
    const double fs = 1.0 / sqrt(1.0 + shift);
    int p, j;
    *chol = 0;
    for (p = 0; p < k; ++p) {
        double v = s->d[p] + shift;
        if (!(v > 0.0) || !isfinite(v)) return 0;
        s->dh[p] = 1.0 / sqrt(v);
    }
    for (j = 0; j < q; ++j) {
        double *col = s->K + (size_t)j * k, f = j < s->c ? 1.0 : fs;
        for (p = 0; p < k; ++p) col[p] *= s->dh[p] * f;
    }
    if (q > 0) {
        sf_syrk_lower('T', q, k, -1.0, s->K, k, 0.0, s->C, q);
        for (j = 0; j < q; ++j) s->C[j + (size_t)j * q] += 1.0;
        *chol = sf_cholesky(q, s->C, q) == SUBSFM_OK;
    } else {
        *chol = 1;
    }
    return 1;
}

/* out := (G + shift)^-1 r (k + e entries, out != r), then off u. The pi block
 * is eliminated first: with v = dh o r_z - Y_F r_e / sqrt(1 + shift) and
 * t = v + Y C^-1 Y^T v, x_z = dh o t and x_e = (r_e - sqrt(1 + shift) Y_F^T t)
 * / (1 + shift). */
static void apply_shifted_inverse(double *out, const double *r, const sf_dlr *s, double shift)
{
    const int k = s->k, c = s->c, e = s->e, q = c + e;
    const double sq = sqrt(1.0 + shift);
    double *t = out, *y = s->kp;
    int p, j;
    for (p = 0; p < k; ++p) t[p] = s->dh[p] * r[p];
    for (j = 0; j < e; ++j) {
        const double *col = s->K + (size_t)(c + j) * k, a = r[k + j] / sq;
        for (p = 0; p < k; ++p) t[p] -= col[p] * a;
    }
    if (q > 0) {
        sf_kernel_dots(y, q, k, s->K, (size_t)k, t);
        (void)sf_cholesky_solve(q, 1, s->C, q, y, q);
        sf_kernel_add_columns(t, k, q, s->K, (size_t)k, y);
    }
    for (j = 0; j < e; ++j)
        out[k + j] = (r[k + j] - sq * sf_dot(s->K + (size_t)(c + j) * k, t, (size_t)k)) / (1.0 + shift);
    for (p = 0; p < k; ++p) out[p] = s->dh[p] * t[p];
    if (s->u != NULL) {
        double a = sf_dot(s->u, out, (size_t)k);
        for (p = 0; p < k; ++p) out[p] -= a * s->u[p];
    }
}

/* out := (G + shift)^-1 r with the Cholesky factor of G + shift in s->C (the
 * dense small-system path), then off u. */
static void apply_dense_inverse(double *out, const double *r, const sf_dlr *s, double shift)
{
    const int n = s->k + s->e;
    (void)shift;
    memcpy(out, r, sizeof(double) * (size_t)n);
    (void)sf_cholesky_solve(n, 1, s->C, n, out, n);
    if (s->u != NULL) {
        double a = sf_dot(s->u, out, (size_t)s->k);
        int p;
        for (p = 0; p < s->k; ++p) out[p] -= a * s->u[p];
    }
}

/* *xx := x . x and *xy := x . y in one pass (the bits of two sf_dot calls). */
static void squared_norm_and_dot(double *xx, double *xy, const double *x, const double *y, int n)
{
    double a = 0.0, b = 0.0;
    int i;
    for (i = 0; i < n; ++i) {
        a += x[i] * x[i];
        b += x[i] * y[i];
    }
    *xx = a;
    *xy = b;
}

typedef void (*dlr_apply)(double *out, const double *r, const sf_dlr *s, double shift);

/* Inverse iteration from the start (or ones) with `apply` = (G + shift)^-1:
 * 1 when it settled, the unit iterate in s->w. */
static int inverse_iteration(sf_dlr *s, double shift, dlr_apply apply)
{
    const int n = s->k + s->e;
    double *x = s->w, *prev = s->prev;
    int i, it;
    if (s->have_start) {
        memcpy(x, s->start, sizeof(double) * (size_t)n);
    } else {
        for (i = 0; i < n; ++i) x[i] = 1.0 / sqrt((double)n);
    }
    for (it = 0; it < DLR_INVERSE_STEPS; ++it) {
        double nrm, diff = 0.0, sgn;
        memcpy(prev, x, sizeof(double) * (size_t)n);
        apply(x, prev, s, shift);
        if (s->dropped)
            for (i = 0; i < s->k; ++i)
                if (s->d[i] == 0.0) x[i] = 0.0; /* a left-out coordinate (G's row and column are 0) */
        squared_norm_and_dot(&nrm, &sgn, x, prev, n); /* |x|^2 and x . prev */
        nrm = sqrt(nrm);
        if (!(nrm > 0.0) || !isfinite(nrm)) return 0;
        sgn = sgn < 0.0 ? -1.0 : 1.0;
        for (i = 0; i < n; ++i) {
            double d;
            x[i] /= nrm;
            d = x[i] - sgn * prev[i];
            diff += d * d;
        }
        if (diff < DLR_SETTLED) return 1;
    }
    return 0;
}

/* Whether forming G (n = k + e unknowns) and iterating with its Cholesky
 * factor costs fewer flops than the capacitance (k q^2 / 2 + q^3 / 6, then
 * 2 k q + q^2 per step) for about 10 steps: small k against many columns (at
 * 20 points (10) has 30). G then lives in the capacitance's slot. */
static int dense_is_cheaper(const sf_dlr *s)
{
    const double k = s->k, q = s->c + s->e, n = s->k + s->e;
    if (s->k + s->e > s->dense_max) return 0;
    return k * k * s->c / 2.0 + n * n * n / 6.0 + 10.0 * n * n < k * q * q / 2.0 + q * q * q / 6.0 + 10.0 * (2.0 * k * q + q * q);
}

/* The lower triangle of G + shift I into s->C (ld n) and its Cholesky factor;
 * then the inverse iteration with it. 1 when it settled. */
static int dense_inverse_iteration(sf_dlr *s, double shift)
{
    const int k = s->k, c = s->c, e = s->e, n = k + e;
    double *G = s->C;
    int i, j;
    if (c > 0) sf_syrk_lower('N', k, c, -1.0, s->K, k, 0.0, G, n);
    else
        for (j = 0; j < k; ++j)
            for (i = j; i < k; ++i) G[i + (size_t)j * n] = 0.0;
    for (i = 0; i < k; ++i) G[i + (size_t)i * n] += s->d[i] + shift;
    for (j = 0; j < e; ++j) {
        for (i = 0; i < k; ++i) G[k + j + (size_t)i * n] = s->K[i + (size_t)(c + j) * k];
        for (i = j; i < e; ++i) G[k + i + (size_t)(k + j) * n] = i == j ? 1.0 + shift : 0.0;
    }
    if (sf_cholesky(n, G, n) != SUBSFM_OK) return 0;
    return inverse_iteration(s, shift, apply_dense_inverse);
}

/* Row p of K' = [J, F, u] (qs entries) into kp, undoing the Woodbury scaling. */
static void secular_row(double *kp, const sf_dlr *s, int p, int scaled, double shift)
{
    const int c = s->c, q = c + s->e;
    const double rf = scaled ? 1.0 / s->dh[p] : 1.0, sq = scaled ? sqrt(1.0 + shift) : 1.0;
    int j;
    for (j = 0; j < q; ++j) kp[j] = s->K[p + (size_t)j * s->k] * rf * (j < c ? 1.0 : sq);
    if (s->u != NULL) kp[q] = s->u[p];
}

/* The secular equation of the top (planar_structured.h): Newton on the
 * (u ? 2nd : 1st) smallest eigenvalue m(lambda) of
 * M(lambda) = diag(I_c, (1 - lambda) I_e, 0_u) - K'^T (D - lambda)^-1 K'
 * inside a bisection bracket below min(D, 1); m' = -|z|^2 - |c_F|^2. The
 * eigenvector [z; -c_F] into s->w (not normalised). */
static subsfm_status secular_smallest(sf_dlr *s, int scaled, double shift)
{
    const int k = s->k, c = s->c, e = s->e, q = c + e, qs = q + (s->u != NULL), idx = s->u != NULL;
    double lo = -HUGE_VAL, hi = e > 0 ? 1.0 : HUGE_VAL, lambda = 0.0, dmax = 0.0;
    int p, a, b, it;
    subsfm_status st;
    for (p = 0; p < k; ++p)
        if (s->d[p] > dmax) dmax = s->d[p];
    for (p = 0; p < k; ++p)
        if (s->d[p] > DLR_UNOBSERVED * dmax && s->d[p] < hi) hi = s->d[p];
    if (!(hi < HUGE_VAL) || !(dmax > 0.0)) return SUBSFM_ERR_DEGENERATE;
    for (it = 0; it < 100; ++it) {
        double m, nz = 0.0, nb = 0.0, next, *cv = s->M + (size_t)idx * qs;
        for (b = 0; b < qs; ++b)
            for (a = 0; a < qs; ++a) s->M[a + (size_t)b * qs] = a != b ? 0.0 : a < c ? 1.0 : a < q ? 1.0 - lambda : 0.0;
        for (p = 0; p < k; ++p) {
            double wgt;
            if (!(s->d[p] > DLR_UNOBSERVED * dmax)) continue;
            wgt = 1.0 / (s->d[p] - lambda);
            secular_row(s->kp, s, p, scaled, shift);
            for (b = 0; b < qs; ++b) {
                const double kb = wgt * s->kp[b];
                for (a = 0; a <= b; ++a) s->M[a + (size_t)b * qs] -= s->kp[a] * kb;
            }
        }
        if ((st = sf_sym_eig('V', qs, s->M, qs, s->ev, s->work, s->lwork)) != SUBSFM_OK) return st;
        m = s->ev[idx];
        for (p = 0; p < k; ++p) {
            double acc = 0.0;
            if (!(s->d[p] > DLR_UNOBSERVED * dmax)) { s->w[p] = 0.0; continue; }
            secular_row(s->kp, s, p, scaled, shift);
            for (a = 0; a < qs; ++a) acc += s->kp[a] * cv[a];
            s->w[p] = acc / (s->d[p] - lambda); /* (D - lambda)^-1 K' c */
            nz += s->w[p] * s->w[p];
        }
        for (a = 0; a < e; ++a) {
            s->w[k + a] = -cv[c + a]; /* pi = -F^T z / (1 - lambda) */
            nb += cv[c + a] * cv[c + a];
        }
        if (!(nz > 0.0) || !isfinite(nz)) return SUBSFM_ERR_DEGENERATE;
        if (fabs(m) <= 1e-14) break; /* the rounding level of M */
        if (m > 0.0) lo = lambda; else hi = lambda;
        next = lambda + m / (nz + nb);
        if (!(next > lo && next < hi)) next = lo > -HUGE_VAL ? 0.5 * (lo + hi) : hi - 1.0 - 2.0 * fabs(hi);
        if (!(hi - lo > 4e-16 * fabs(hi))) break;
        lambda = next;
    }
    return SUBSFM_OK;
}

/* G_pp = d_p - |J_p|^2 from K as it is (scaled by woodbury_factor or not). */
static double diagonal_entry(const sf_dlr *s, int p, int scaled, double shift)
{
    double g = 0.0;
    int j;
    for (j = 0; j < s->c; ++j) g += s->K[p + (size_t)j * s->k] * s->K[p + (size_t)j * s->k];
    return s->d[p] - (scaled ? g * (s->d[p] + shift) : g);
}

/* The coordinate that a unit x (k entries, e = 0, no u) sits on when it is
 * a barely observed one (see planar_structured.h), else -1; *limit the
 * G_pp below which a coordinate counts as barely observed (1e-2 of the mean). */
static int localised_coordinate(const double *x, const sf_dlr *s, int scaled, double shift, double *limit)
{
    double big = 0.0, mean = 0.0;
    int p, at = -1;
    if (s->e != 0 || s->u != NULL) return -1;
    for (p = 0; p < s->k; ++p)
        if (x[p] * x[p] > big) { big = x[p] * x[p]; at = p; }
    if (!(big > 0.5)) return -1;
    for (p = 0; p < s->k; ++p) mean += diagonal_entry(s, p, scaled, shift) / s->k;
    *limit = 1e-2 * mean;
    return diagonal_entry(s, at, scaled, shift) < *limit ? at : -1;
}

/* Leaves out every coordinate with G_pp below limit (d_p = 0, its row of K
 * 0, its start 0) and undoes the Woodbury scaling of K (e = 0: one factor
 * per row) for the next solve. All of them at once: left one by one, the
 * next weakest takes the answer's place or, with a smallest eigenvalue
 * near the answer's, the inverse iteration does not settle (measured at
 * 10^4 points: 3 solves of 60 steps and the secular equation, against 2). */
static void drop_weak_coordinates(sf_dlr *s, double limit, int scaled, double shift)
{
    int p, j;
    for (p = 0; p < s->k; ++p) {
        const int drop = diagonal_entry(s, p, scaled, shift) < limit;
        for (j = 0; j < s->c; ++j) {
            double *kpj = s->K + p + (size_t)j * s->k;
            *kpj = drop ? 0.0 : scaled ? *kpj / s->dh[p] : *kpj;
        }
        if (drop) {
            s->d[p] = 0.0;
            if (s->have_start) s->start[p] = 0.0;
        }
    }
    s->dropped = 1;
}

/* One solve of sf_dlr_smallest into s->w; *scaled: K holds Y. */
static subsfm_status smallest_once(sf_dlr *s, double shift, int *scaled)
{
    subsfm_status st;
    int chol = 0;
    *scaled = 0;
    if (dense_is_cheaper(s)) {
        if (s->secular_only || !dense_inverse_iteration(s, shift))
            if ((st = secular_smallest(s, 0, shift)) != SUBSFM_OK) return st;
    } else {
        *scaled = woodbury_factor(s, shift, &chol);
        if (!(*scaled && chol && !s->secular_only && inverse_iteration(s, shift, apply_shifted_inverse)))
            if ((st = secular_smallest(s, *scaled, shift)) != SUBSFM_OK) return st;
    }
    return SUBSFM_OK;
}

subsfm_status sf_dlr_smallest(double *x, sf_dlr *s)
{
    const int n = s->k + s->e;
    double dmax, shift, nrm, limit = 0.0;
    int i, scaled = 0, round;
    subsfm_status st;
    if (s->k < 1 || s->k > s->kmax || s->c < 0 || s->e < 0 || s->e > 3 || s->c + s->e > s->qmax ||
        (s->u != NULL && s->e > 0))
        return SUBSFM_ERR_INTERNAL;
    if (s->rows < n - 1 - (s->u != NULL)) return SUBSFM_ERR_DEGENERATE;
    s->dropped = 0;
    dmax = largest_diagonal(s);
    if (!(dmax > 0.0) || !isfinite(dmax)) return SUBSFM_ERR_DEGENERATE;
    shift = 1e-12 * dmax;
    for (round = 0;; ++round) {
        if ((st = smallest_once(s, shift, &scaled)) != SUBSFM_OK) return st;
        nrm = sqrt(sf_dot(s->w, s->w, (size_t)n));
        if (!(nrm > 0.0) || !isfinite(nrm)) return SUBSFM_ERR_DEGENERATE;
        for (i = 0; i < n; ++i) x[i] = s->w[i] / nrm;
        if (round == DLR_RESCUES || localised_coordinate(x, s, scaled, shift, &limit) < 0) return SUBSFM_OK;
        drop_weak_coordinates(s, limit, scaled, shift);
    }
}

/* ---- the planar systems ----------------------------------------------------------- */

static void system_start(sf_dlr *s, int k, int e)
{
    s->k = k;
    s->c = 0;
    s->e = e;
    s->rows = 0;
    s->u = NULL;
    s->have_start = 0;
    s->dropped = 0;
    memset(s->d, 0, sizeof(double) * (size_t)k);
}

/* Row p of G_p = M_p^T W_p (3 x 5, M_p = [-1 0 x; 0 -1 y]): -W_x, -W_y, x W_x + y W_y. */
static void point_flow_basis(double G[15], const sf_planar_frame *f, int p)
{
    const int np = f->np, n2 = 2 * np;
    const double x = f->xs[p], y = f->ys[p];
    int c;
    for (c = 0; c < 5; ++c) {
        const double wx = f->w5[p + (size_t)c * n2], wy = f->w5[np + p + (size_t)c * n2];
        G[3 * c] = -wx;
        G[3 * c + 1] = -wy;
        G[3 * c + 2] = x * wx + y * wy;
    }
}

subsfm_status sf_planar_bases_system(sf_dlr *s, const double *Vs, int mv, const sf_planar_frame *f)
{
    const int np = f->np;
    double R[9], VV[9] = { 0 }, ev[3];
    int p, i, j, a, b, c, cols = mv == 1 ? 10 : 15;
    subsfm_status st;
    if (mv < 1 || cols > s->qmax || np > s->kmax) return SUBSFM_ERR_INTERNAL;
    system_start(s, np, 0);
    s->c = cols;
    s->rows = mv * 2 * (2 * np - 3);
    if (mv == 1) { /* R = V: the columns B(v_j)^T W themselves */
        memcpy(R, Vs, 6 * sizeof(double));
        R[6] = R[7] = R[8] = 0.0;
    } else { /* R R^T = sum v v^T by its eigenvectors */
        for (i = 0; i < mv; ++i)
            for (j = 0; j < 2; ++j)
                for (a = 0; a < 3; ++a)
                    for (b = 0; b < 3; ++b) VV[a + 3 * b] += Vs[6 * i + 3 * j + a] * Vs[6 * i + 3 * j + b];
        memcpy(R, VV, sizeof R);
        if ((st = sf_sym_eig('V', 3, R, 3, ev, s->work, s->lwork)) != SUBSFM_OK) return st;
        for (j = 0; j < 3; ++j)
            for (a = 0; a < 3; ++a) R[a + 3 * j] *= ev[j] > 0.0 ? sqrt(ev[j]) : 0.0;
    }
    for (p = 0; p < np; ++p) {
        double G[15];
        point_flow_basis(G, f, p);
        for (i = 0; i < mv; ++i)
            for (j = 0; j < 2; ++j) {
                const double *v = Vs + 6 * i + 3 * j;
                double dx = v[2] * f->xs[p] - v[0], dy = v[2] * f->ys[p] - v[1];
                s->d[p] += dx * dx + dy * dy;
            }
        for (j = 0; j < cols / 5; ++j)
            for (c = 0; c < 5; ++c)
                s->K[p + (size_t)(5 * j + c) * np] =
                    R[3 * j] * G[3 * c] + R[3 * j + 1] * G[3 * c + 1] + R[3 * j + 2] * G[3 * c + 2];
    }
    return SUBSFM_OK;
}

void sf_planar_b_system_start(sf_dlr *s, int np) { system_start(s, np, 0); }

subsfm_status sf_planar_b_system_add(sf_dlr *s, const double a1[3], const double a2[3], const double b[3],
                                     const double *s_full, const sf_planar_frame *f, double *buf)
{
    const int np = f->np, n2 = 2 * np;
    double *src = buf, *wq = buf + 5 * (size_t)np, *g = wq + 5 * (size_t)np;
    int p, j, c;
    subsfm_status st;
    if (s->c + 10 > s->qmax || np != s->k) return SUBSFM_ERR_INTERNAL;
    for (p = 0; p < np; ++p) {
        /* n_p = (-t_y, t_x) / |t| spans the complement of B(b) at p (x alone at its focus of expansion) */
        double x = f->xs[p], y = f->ys[p], tx = b[2] * x - b[0], ty = b[2] * y - b[1];
        double l = sqrt(tx * tx + ty * ty), n0 = 1.0, n1 = 0.0;
        if (l > 1e-300) { n0 = -ty / l; n1 = tx / l; }
        src[p] = n0 * (-x * y) + n1 * (-(1.0 + y * y));
        src[p + np] = n0 * (1.0 + x * x) + n1 * (x * y);
        src[p + 2 * (size_t)np] = n0 * (-y) + n1 * x;
        for (j = 0; j < 2; ++j)
            src[p + (size_t)(3 + j) * np] = n0 * s_full[p + (size_t)j * n2] + n1 * s_full[np + p + (size_t)j * n2];
        g[p] = n0 * (a1[2] * x - a1[0]) + n1 * (a1[2] * y - a1[1]);
        g[np + p] = n0 * (a2[2] * x - a2[0]) + n1 * (a2[2] * y - a2[1]);
    }
    if ((st = sf_planar_orthonormal_columns(wq, np, src, np, np, 5)) != SUBSFM_OK) return st;
    for (j = 0; j < 2; ++j) {
        const double *gj = g + (size_t)j * np;
        for (c = 0; c < 5; ++c) {
            double *col = s->K + (size_t)(s->c + 5 * j + c) * np;
            const double *wc = wq + (size_t)c * np;
            for (p = 0; p < np; ++p) col[p] = gj[p] * wc[p];
        }
        for (p = 0; p < np; ++p) s->d[p] += gj[p] * gj[p];
    }
    s->c += 10;
    s->rows += 2 * (np - 3);
    return SUBSFM_OK;
}

/* The rotation (cs, sn) with [cs -sn; sn cs]^T [a b; b d] [cs -sn; sn cs]
 * diagonal (Jacobi), and that diagonal. */
static void symmetric_2x2_rotation(double *cs, double *sn, double *l1, double *l2, double a, double b, double d)
{
    double tau, t;
    if (b == 0.0) {
        *cs = 1.0; *sn = 0.0; *l1 = a; *l2 = d;
        return;
    }
    tau = (d - a) / (2.0 * b);
    t = (tau >= 0.0 ? 1.0 : -1.0) / (fabs(tau) + sqrt(1.0 + tau * tau));
    *cs = 1.0 / sqrt(1.0 + t * t);
    *sn = t * *cs;
    *l1 = a - t * b;
    *l2 = d + t * b;
}

void sf_planar_intersection_system(sf_dlr *s, double *rot, const sf_planar_frame *f)
{
    const int np = f->np, n2 = 2 * np, k = 3 * np;
    const double st = 1.0 / sqrt((double)k);
    int p, c;
    system_start(s, k, 0);
    s->c = 10;
    s->rows = 2 * (n2 - 3);
    s->have_start = 1;
    for (p = 0; p < np; ++p) {
        const double x = f->xs[p], y = f->ys[p];
        double cs, sn, l1, l2;
        symmetric_2x2_rotation(&cs, &sn, &l1, &l2, 2.0, x, x * x + y * y);
        rot[p] = cs;
        rot[np + p] = sn;
        s->d[p] = l1 > 0.0 ? l1 : 0.0;
        s->d[np + p] = 1.0;
        s->d[2 * np + p] = l2 > 0.0 ? l2 : 0.0;
        s->start[p] = (cs - sn) * st; /* the rotated vector of ones */
        s->start[np + p] = st;
        s->start[2 * np + p] = (sn + cs) * st;
        for (c = 0; c < 5; ++c) {
            const double wx = f->w5[p + (size_t)c * n2], wy = f->w5[np + p + (size_t)c * n2];
            const double jz1 = x * wx + y * wy; /* C_0 = [W_x; -W_y; 0], C_1 = [W_x; 0; x W_x + y W_y] */
            double *c0 = s->K + (size_t)c * k, *c1 = s->K + (size_t)(5 + c) * k;
            c0[p] = cs * wx;
            c0[np + p] = -wy;
            c0[2 * np + p] = sn * wx;
            c1[p] = cs * wx - sn * jz1;
            c1[np + p] = 0.0;
            c1[2 * np + p] = sn * wx + cs * jz1;
        }
    }
}

void sf_planar_intersection_unrotate(double *y, const double *rot, int np)
{
    int p;
    for (p = 0; p < np; ++p) {
        const double cs = rot[p], sn = rot[np + p], u1 = y[p], u2 = y[2 * np + p];
        y[p] = cs * u1 + sn * u2;
        y[2 * np + p] = -sn * u1 + cs * u2;
    }
}

void sf_planar_normal_system(sf_dlr *s, const double *bt, const sf_planar_frame *f)
{
    static const double sgn[3] = { 1.0, 1.0, -1.0 };
    const int np = f->np, n2 = 2 * np;
    int p, w, c;
    system_start(s, np, 3);
    s->c = 15;
    s->rows = 3 * (n2 - 3);
    for (p = 0; p < np; ++p) {
        const double x = f->xs[p], y = f->ys[p];
        for (w = 0; w < 3; ++w) {
            const double ex = w == 0 ? 1.0 : w == 1 ? 0.0 : x, ey = w == 0 ? 0.0 : w == 1 ? 1.0 : y;
            s->d[p] += ex * ex + ey * ey;
            for (c = 0; c < 5; ++c)
                s->K[p + (size_t)(5 * w + c) * np] = ex * f->w5[p + (size_t)c * n2] + ey * f->w5[np + p + (size_t)c * n2];
            s->K[p + (size_t)(15 + w) * np] = -sgn[w] * (ex * bt[p] + ey * bt[np + p]);
        }
    }
}
