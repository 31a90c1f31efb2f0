/* planar_steps.c - the systems of paper 000, section 3, for planar motion:
 * single b (6)-(9), multiple b (10)-(12) (Algorithm 2), intersection
 * (13)-(15) (Algorithm 3), hybrid (section 3.3) and a caller-known normal,
 * and sf_planar_solve_system, which runs the one a method asks for. See
 * planar.h for the notation, the re-derived equation (9) and the one
 * departure (U eliminated by variable projection); the shared algebra is in
 * planar_algebra.c, the hook into the driver in planar_method.c. */
#include "planar.h"
#include "core/linalg.h"
#include <math.h>
#include <string.h>

/* ---- the systems ------------------------------------------------------------------ */

/* Re-solve (5) with every V^i fixed: H Phi(z) V^i = S U^i for z, the U^i
 * eliminated: the null vector of the stacked (I - P_S) H_{V_j^i}. z (unit,
 * positive) into ws->sol[0..np). */
static subsfm_status depths_for_bases(const double *Vs, int mv, sf_planar_ws *ws)
{
    /* H^T (I - P_S) H = I - W W^T with W = [Q1, S~] (2np x 5, orthonormal: the
     * rotational flows and the structure factor), and B(v) has two entries
     * per column, so the normal equations are diagonal minus rank 10 (one V)
     * or 15 (several: sf_planar_bases_system), with no H at all. */
    subsfm_status st = sf_planar_bases_system(&ws->sys, Vs, mv, &ws->frame);
    if (st == SUBSFM_OK) st = sf_planar_system_null_vector(ws);
    return st != SUBSFM_OK ? st : sf_planar_make_depths_positive(ws->sol, ws->np);
}

/* The blocks N_b H_a1 and N_b H_a2 of (8)-(10), each projected off N_b S
 * (U eliminated), added to ws->sys (sf_planar_b_system_add): in the per-point
 * basis n_p of the complement of range(B(b)) each block is diagonal minus
 * rank 5, no H and no QR of size np. */
static subsfm_status add_b_blocks(const double a1[3], const double a2[3], const double b[3], sf_planar_ws *ws)
{
    return sf_planar_b_system_add(&ws->sys, a1, a2, b, ws->s_full, &ws->frame, ws->bbuf);
}

/* Single b, paper 000 (6)-(9) for any b: z (unit, positive) into ws->sol,
 * the plane basis V, and v1^2 + v2^2. */
static subsfm_status single_b(double V[6], double *vsq, const double bin[3], sf_planar_ws *ws)
{
    int np = ws->np, n2 = 2 * np, r = n2 - 3, i, j;
    double a1[3], a2[3], b[3], *zeta1 = ws->zeta1, *u = ws->vecs + 2 * (size_t)n2, *start, nz, vtv, d, lam, v1, v2;
    subsfm_status st;
    sf_planar_basis_around(a1, a2, b, bin);
    sf_planar_b_system_start(&ws->sys, np);
    if ((st = add_b_blocks(a1, a2, b, ws)) != SUBSFM_OK) return st;
    /* zeta1 = b . (x, y, 1) is an exact null vector of G for any data (the
     * additional solution of (8)): it is left out of the system (rather than
     * relying on the order of eigenvectors), and the null vector zeta2 is taken
     * in its complement. The first iterate is that of the dense path, which
     * deflated zeta1 by the Householder reflector P0 (P0 e_0 = +-zeta1 / |zeta1|)
     * and started from the ones of the trailing block: P0 [0; 1] / sqrt(np - 1). */
    for (i = 0; i < np; ++i) zeta1[i] = b[0] * ws->xs[i] + b[1] * ws->ys[i] + b[2];
    nz = sqrt(sf_dot(zeta1, zeta1, np));
    if (!(nz > 0.0)) return SUBSFM_ERR_DEGENERATE;
    for (i = 0; i < np; ++i) u[i] = zeta1[i] / nz;
    start = ws->sys.start;
    start[0] = 0.0;
    for (i = 1; i < np; ++i) start[i] = 1.0 / sqrt((double)(np - 1));
    vtv = 2.0 + 2.0 * fabs(u[0]); /* |u + sign(u_0) e_0|^2 */
    for (i = 1, d = 0.0; i < np; ++i) d += u[i] * start[i];
    for (i = 0; i < np; ++i) start[i] -= 2.0 * d / vtv * (u[i] + (i == 0 ? (u[0] >= 0.0 ? 1.0 : -1.0) : 0.0));
    ws->sys.u = u;
    ws->sys.have_start = 1;
    if ((st = sf_planar_system_null_vector(ws)) != SUBSFM_OK) return st;
    /* lambda, v1, v2 from (9) with z = lambda zeta1 + zeta2:
     *   lambda H_aj zeta1 + v_j H_b zeta2 + lambda v_j H_b zeta1 + H_aj zeta2 = S U_j;
     * the projector off w = H_b zeta1 and off S cancels the bilinear term and
     * U. Columns of hv: H_a1 zeta1, H_a2 zeta1, H_b zeta1, H_b zeta2,
     * H_a1 zeta2, H_a2 zeta2 (rows 3..); q3 the basis of [S, w]. */
    {
        double *hv = ws->vecs, *q3 = ws->vecs + 6 * (size_t)n2, *src = ws->vecs + 9 * (size_t)n2;
        sf_planar_flow_vector(hv, a1, zeta1, ws);
        sf_planar_flow_vector(hv + n2, a2, zeta1, ws);
        sf_planar_flow_vector(hv + 2 * (size_t)n2, b, zeta1, ws);
        sf_planar_flow_vector(hv + 3 * (size_t)n2, b, ws->sol, ws);
        sf_planar_flow_vector(hv + 4 * (size_t)n2, a1, ws->sol, ws);
        sf_planar_flow_vector(hv + 5 * (size_t)n2, a2, ws->sol, ws);
        if ((st = sf_planar_apply_h(ws, hv, 6)) != SUBSFM_OK) return st;
        memcpy(src, ws->s_h + 3, sizeof(double) * (size_t)r);
        memcpy(src + r, ws->s_h + 3 + n2, sizeof(double) * (size_t)r);
        memcpy(src + 2 * (size_t)r, hv + 2 * (size_t)n2 + 3, sizeof(double) * (size_t)r);
        if ((st = sf_planar_orthonormal_columns(q3, r, src, r, r, 3)) != SUBSFM_OK) return st;
        memset(ws->ls_a, 0, sizeof(double) * (size_t)6 * r);
        for (j = 0; j < 2; ++j) {
            double *ca = ws->ls_a + (size_t)j * r, *cv = ws->ls_a + (size_t)(1 + j) * 2 * r + (size_t)j * r;
            double *rb = ws->ls_b + (size_t)j * r;
            for (i = 0; i < r; ++i) {
                ca[i] = hv[(size_t)j * n2 + 3 + i];
                cv[i] = hv[3 * (size_t)n2 + 3 + i];
                rb[i] = -hv[(size_t)(4 + j) * n2 + 3 + i];
            }
            sf_planar_project_off(ca, q3, r, 3, r);
            sf_planar_project_off(cv, q3, r, 3, r);
            sf_planar_project_off(rb, q3, r, 3, r);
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
    sf_planar_basis_around(e1, e2, nn, n);
    for (i = 0; i < m; ++i) {
        double ph = phase + SF_PLANAR_TWO_PI * i / m;
        for (k = 0; k < 3; ++k)
            bs[3 * i + k] = cos(alpha) * nn[k] + sin(alpha) * (cos(ph) * e1[k] + sin(ph) * e2[k]);
    }
}

/* (10): z from the stacked blocks N_b H_a1, N_b H_a2 of every b (U
 * eliminated), unit and positive, into ws->sol. basis[9 m] receives the
 * frame a1, a2, b of each b. */
static subsfm_status multiple_b_depths(double *basis, const double *bs, int m, sf_planar_ws *ws)
{
    int np = ws->np, i;
    subsfm_status st;
    sf_planar_b_system_start(&ws->sys, np); /* diagonal minus rank 10 m */
    for (i = 0; i < m; ++i) {
        double *a1 = basis + 9 * i, *a2 = a1 + 3, *b = a1 + 6;
        sf_planar_basis_around(a1, a2, b, bs + 3 * i);
        if ((st = add_b_blocks(a1, a2, b, ws)) != SUBSFM_OK) return st;
    }
    if ((st = sf_planar_system_null_vector(ws)) != SUBSFM_OK) return st;
    return sf_planar_make_depths_positive(ws->sol, np);
}

/* (11) H_b z v_j = S U_j - H_aj z for each b, with U_j eliminated: v_j
 * minimises |(I - P_S)(H_b z v_j + H_aj z)|, and V^i = [a1 + v1 b, a2 + v2 b]
 * into Vs[6 m]. Per b, columns 0..2 of vecs: H_b z, H_a1 z, H_a2 z. */
static subsfm_status multiple_b_plane_bases(double *Vs, const double *basis, int m, sf_planar_ws *ws)
{
    int np = ws->np, n2 = 2 * np, r = n2 - 3, i, j, q;
    subsfm_status st;
    for (i = 0; i < m; ++i) {
        double *hb = ws->vecs + 3, hh;
        for (j = 0; j < 3; ++j)
            sf_planar_flow_vector(ws->vecs + (size_t)j * n2, basis + 9 * i + 3 * ((j + 2) % 3), ws->sol, ws);
        if ((st = sf_planar_apply_h(ws, ws->vecs, 3)) != SUBSFM_OK) return st;
        sf_planar_project_off(hb, ws->qs, r, 2, r);
        hh = sf_dot(hb, hb, r);
        if (!(hh > 0.0)) return SUBSFM_ERR_DEGENERATE;
        for (j = 0; j < 2; ++j) {
            double *ha = ws->vecs + (size_t)(1 + j) * n2 + 3, v;
            sf_planar_project_off(ha, ws->qs, r, 2, r);
            v = -sf_dot(hb, ha, r) / hh;
            if (!isfinite(v)) return SUBSFM_ERR_DEGENERATE;
            for (q = 0; q < 3; ++q) Vs[6 * i + 3 * j + q] = basis[9 * i + 3 * j + q] + v * basis[9 * i + 6 + q];
        }
    }
    return SUBSFM_OK;
}

/* The normal: leading left singular vector of Pi = [pi^1 ... pi^m],
 * pi^i = V^i_1 x V^i_2, each normalised (a departure: the printed Pi weights
 * a b by |pi^i|, which grows as b leaves the normal). Column signs do not
 * matter: Pi Pi^T. */
static subsfm_status normal_of_plane_bases(double normal[3], const double *Vs, int m, sf_planar_ws *ws)
{
    double g[9];
    int i, q, p;
    memset(g, 0, sizeof g);
    for (i = 0; i < m; ++i) {
        double pi[3], n;
        sf_cross3(pi, Vs + 6 * i, Vs + 6 * i + 3);
        n = sf_norm3(pi);
        if (!(n > 0.0)) return SUBSFM_ERR_DEGENERATE;
        for (q = 0; q < 3; ++q)
            for (p = 0; p < 3; ++p) g[q + 3 * p] += pi[q] * pi[p] / (n * n);
    }
    return sf_planar_top_eigenvector3(normal, g, ws);
}

/* (12): A = (1/m) sum_i V^i (U^i)^-1, U^i from (5) given z (ws->sol). */
static subsfm_status multiple_b_translations(double A[6], const double *Vs, int m, sf_planar_ws *ws)
{
    int i, q;
    subsfm_status st;
    memset(A, 0, 6 * sizeof(double));
    for (i = 0; i < m; ++i) {
        double Ai[6];
        if ((st = sf_planar_translations_for_basis(Ai, Vs + 6 * i, ws->sol, ws)) != SUBSFM_OK) return st;
        for (q = 0; q < 6; ++q) A[q] += Ai[q] / m;
    }
    return SUBSFM_OK;
}

/* Multiple b, Algorithm 2 step 3: z from (10), v_j^i from (11), z re-solved
 * with the V^i ("given v_j^i one can improve the estimates for {Z^-1} and
 * U_j^i"), the normal from Pi, A from (12). */
static subsfm_status multiple_b(double A[6], double normal[3], const double *bs, int m, sf_planar_ws *ws)
{
    double Vs[6 * SF_PLANAR_MAX_B], basis[9 * SF_PLANAR_MAX_B];
    subsfm_status st;
    if ((st = multiple_b_depths(basis, bs, m, ws)) != SUBSFM_OK) return st;
    if ((st = multiple_b_plane_bases(Vs, basis, m, ws)) != SUBSFM_OK) return st;
    if ((st = depths_for_bases(Vs, m, ws)) != SUBSFM_OK) return st;
    if ((st = normal_of_plane_bases(normal, Vs, m, ws)) != SUBSFM_OK) return st;
    return multiple_b_translations(A, Vs, m, ws);
}

/* (15) with U eliminated: (I - P_S)[H_x -H_y 0; H_x 0 H_z][Y_x; Y_y; Y_z] = 0,
 * then z (ws->sol[0..np), unit, positive) as the leading left singular vector
 * of [Y_x Y_y Y_z]. With M = H^T (I - P_S) H = I - W W^T the normal equations
 * are per point a 3 x 3 block minus rank 10 (sf_planar_intersection_system,
 * which rotates each block to diagonal): no H, no 3np x 3np matrix. When a
 * component of pi is zero the null space has two dimensions ((15) has the
 * two solutions of the paper); every vector in it still gives [Y_x Y_y Y_z]
 * of rank one along z, so any null vector will do. */
static subsfm_status intersection_depths(sf_planar_ws *ws)
{
    int np = ws->np;
    subsfm_status st;
    sf_planar_intersection_system(&ws->sys, ws->rot, &ws->frame);
    if ((st = sf_planar_system_null_vector(ws)) != SUBSFM_OK) return st;
    sf_planar_intersection_unrotate(ws->sol, ws->rot, np);
    memcpy(ws->vecs, ws->sol, sizeof(double) * 3 * (size_t)np);
    if ((st = sf_planar_leading_left_vector(ws->sol, ws->vecs, np, np, ws)) != SUBSFM_OK) return st;
    return sf_planar_make_depths_positive(ws->sol, np);
}

/* out (2np) := (I - W W^T) v: H^T (I - P_S) H applied to a displacement-space vector. */
static void project_off_w(double *out, const double *v, const sf_planar_ws *ws)
{
    int n2 = 2 * ws->np;
    memcpy(out, v, sizeof(double) * (size_t)n2);
    sf_planar_project_off(out, ws->w5, n2, 5, n2);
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
    int np = ws->np, n2 = 2 * np, q, p, w, v;
    const double sgn[3] = { 1.0, 1.0, -1.0 };
    double *ez = ws->vecs, *mez = ws->vecs + 3 * (size_t)n2, *bt = ws->vecs + 6 * (size_t)n2;
    double g3[9], cvec[3], nb, nn;
    subsfm_status st;
    for (w = 0; w < 3; ++w) {
        e_times(ez + (size_t)w * n2, w, ws->sol, ws);
        project_off_w(mez + (size_t)w * n2, ez + (size_t)w * n2, ws);
    }
    for (w = 0; w < 3; ++w)
        for (v = 0; v < 3; ++v)
            g3[w + 3 * v] = sgn[w] * sgn[v] * sf_dot(ez + (size_t)w * n2, mez + (size_t)v * n2, n2);
    if ((st = sf_planar_top_eigenvector3(cvec, g3, ws)) != SUBSFM_OK) return st;
    for (p = 0; p < n2; ++p)
        bt[p] = sgn[0] * cvec[0] * mez[p] + sgn[1] * cvec[1] * mez[p + n2] + sgn[2] * cvec[2] * mez[p + 2 * (size_t)n2];
    nb = sqrt(sf_dot(bt, bt, n2));
    if (!(nb > 0.0) || !isfinite(nb)) return SUBSFM_ERR_DEGENERATE;
    for (p = 0; p < n2; ++p) bt[p] /= nb;
    sf_planar_normal_system(&ws->sys, bt, &ws->frame); /* diagonal minus rank 15, and pi */
    if ((st = sf_planar_system_null_vector(ws)) != SUBSFM_OK) return st;
    for (q = 0; q < 3; ++q) normal[q] = ws->sol[np + q];
    nn = sf_norm3(normal);
    if (!(nn > 0.0) || !isfinite(nn)) return SUBSFM_ERR_DEGENERATE;
    for (q = 0; q < 3; ++q) normal[q] /= nn;
    return sf_planar_make_depths_positive(ws->sol, np);
}

/* A for the plane with this normal: V spans the plane, T = V U^-1 M^T. */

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
        if (st == SUBSFM_OK) st = sf_planar_translations_for_basis(Ab, V, ws->sol, ws);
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


/* The normal equations of every planar system see H only through the
 * reflectors of Psi, S in H coordinates (ws->s_h, ws->qs) and W = [Q1, S~]
 * (ws->w5, orthonormal, 2np x 5: H^T (I - P_S) H = I - W W^T). A call with
 * the factor of the previous call (the same qr and qtau, within one layout:
 * the solve's QR of Psi) and the same S_full bits finds them in place: the
 * axis starts of a planar estimate and its system share one structure. */
static subsfm_status prepare_structure(const double *qr, const double *qtau, const double *S_full,
                                       sf_planar_ws *ws)
{
    int n2 = 2 * ws->np, j;
    double *src = ws->ls_a; /* 2np x 5 (fits: ls_a has 6(2np-3) >= 10np doubles for np >= 9) */
    subsfm_status s;
    ws->frame.np = ws->np;
    ws->frame.xs = ws->xs;
    ws->frame.ys = ws->ys;
    ws->frame.w5 = ws->w5;
    if (ws->structure_ready && memcmp(ws->s_full, S_full, sizeof(double) * (size_t)n2 * 2) == 0) return SUBSFM_OK;
    ws->structure_ready = 0;
    memcpy(ws->s_full, S_full, sizeof(double) * (size_t)n2 * 2);
    memcpy(ws->s_h, S_full, sizeof(double) * (size_t)n2 * 2);
    if ((s = sf_planar_apply_h(ws, ws->s_h, 2)) != SUBSFM_OK) return s;
    if ((s = sf_planar_orthonormal_columns(ws->qs, n2 - 3, ws->s_h + 3, n2, n2 - 3, 2)) != SUBSFM_OK) return s;
    /* W = [Q1, S~]: Q1 = Q_psi [I3; 0], then S_full orthonormalised against it */
    memset(src, 0, sizeof(double) * (size_t)n2 * 3);
    for (j = 0; j < 3; ++j) src[j + (size_t)j * n2] = 1.0;
    s = sf_qr_apply('L', 'N', n2, 3, 3, qr, n2, qtau, src, n2, ws->work, ws->lwork);
    if (s != SUBSFM_OK) return s;
    memcpy(src + (size_t)3 * n2, S_full, sizeof(double) * (size_t)n2 * 2);
    s = sf_planar_orthonormal_columns(ws->w5, n2, src, n2, n2, 5);
    ws->structure_ready = s == SUBSFM_OK;
    return s;
}

/* V fixed by a caller's normal: (5) solved for z and U. */
static subsfm_status known_normal_solution(double A[6], double nrm[3], const double normal[3],
                                           sf_planar_ws *ws)
{
    double V[6], b[3];
    subsfm_status s;
    sf_planar_basis_around(V, V + 3, b, normal);
    if ((s = depths_for_bases(V, 1, ws)) != SUBSFM_OK) return s;
    if ((s = sf_planar_translations_for_basis(A, V, ws->sol, ws)) != SUBSFM_OK) return s;
    memcpy(nrm, b, 3 * sizeof(double));
    return SUBSFM_OK;
}

/* Single b along one axis (0..2), or the best of X, Y, Z every iteration
 * (axis < 0: Algorithm 2 step 1(c)). */
static subsfm_status single_b_solution(double A[6], double nrm[3], int axis, sf_planar_ws *ws)
{
    double b[3] = { 0.0, 0.0, 0.0 }, V[6], vsq;
    subsfm_status s;
    if (axis < 0 || axis > 2) return best_axis_single_b(A, nrm, ws);
    b[axis] = 1.0;
    if ((s = single_b(V, &vsq, b, ws)) != SUBSFM_OK) return s;
    if ((s = sf_planar_translations_for_basis(A, V, ws->sol, ws)) != SUBSFM_OK) return s;
    sf_cross3(nrm, V, V + 3);
    return SUBSFM_OK;
}

/* Algorithm 2: m b's on the cone around the current normal (the axis
 * single-b answer's at the start; the phase drawn once per solve), then
 * multiple b (10)-(12). */
static subsfm_status multiple_b_solution(double A[6], double nrm[3], const sf_planar_params *p,
                                         sf_planar_state *st, sf_planar_ws *ws)
{
    double bs[3 * SF_PLANAR_MAX_B], start[3];
    subsfm_status s;
    if (st->have_normal) {
        memcpy(start, st->normal, sizeof start);
    } else if ((s = best_axis_single_b(A, start, ws)) != SUBSFM_OK) {
        return s;
    }
    if (!st->have_phase) {
        st->phase = SF_PLANAR_TWO_PI * sf_rng_uniform(&st->rng);
        st->have_phase = 1;
    }
    cone_of_b(bs, p->m, p->alpha, start, st->phase);
    if (p->m == 1) {
        /* one b leaves the extra solution of (8) in the null space of (10):
         * the single-b algorithm with that b resolves it */
        double V[6], vsq;
        if ((s = single_b(V, &vsq, bs, ws)) != SUBSFM_OK) return s;
        if ((s = sf_planar_translations_for_basis(A, V, ws->sol, ws)) != SUBSFM_OK) return s;
        sf_cross3(nrm, V, V + 3);
        return SUBSFM_OK;
    }
    return multiple_b(A, nrm, bs, p->m, ws);
}

/* Hybrid, section 3.3: the depths of the multiple-b step (10) are kept; the
 * normal from (13) given them, and T from (5) with that normal. */
static subsfm_status hybrid_solution(double A[6], double nrm[3], const sf_planar_params *p,
                                     sf_planar_state *st, sf_planar_ws *ws)
{
    const int np = ws->np;
    subsfm_status s = multiple_b_solution(A, nrm, p, st, ws);
    if (s != SUBSFM_OK) return s;
    memcpy(ws->zkeep, ws->sol, sizeof(double) * (size_t)np);
    if ((s = intersection_normal(nrm, ws)) != SUBSFM_OK) return s;
    memcpy(ws->sol, ws->zkeep, sizeof(double) * (size_t)np);
    return sf_planar_translations_for_normal(A, ws->sol, nrm, ws);
}

/* Intersection, Algorithm 3: z from (15), the normal from (13), T from (5). */
static subsfm_status intersection_solution(double A[6], double nrm[3], sf_planar_ws *ws)
{
    subsfm_status s;
    if ((s = intersection_depths(ws)) != SUBSFM_OK) return s;
    if ((s = intersection_normal(nrm, ws)) != SUBSFM_OK) return s;
    return sf_planar_translations_for_normal(A, ws->sol, nrm, ws);
}

subsfm_status sf_planar_solve_system(double *z, double A[6], double normal[3], const double *xs,
                                     const double *ys, int np, const double *qr, const double *qtau,
                                     const double *S_full, const sf_planar_params *p,
                                     sf_planar_state *st, sf_planar_ws *ws)
{
    double An[6], nrm[3];
    subsfm_status s;
    if (np < SF_PLANAR_MIN_POINTS || np != ws->np || p->m < 1 || p->m > SF_PLANAR_MAX_B) return SUBSFM_ERR_INTERNAL;
    if (p->method == SF_PLANAR_INTERSECTION && ws->kmax < 3 * np) return SUBSFM_ERR_INTERNAL;
    if (p->m > 1 && (p->method == SF_PLANAR_MULTIPLE_B || p->method == SF_PLANAR_HYBRID) && 10 * p->m > ws->sys.qmax)
        return SUBSFM_ERR_INTERNAL;
    ws->xs = xs;
    ws->ys = ys;
    if (qr != ws->qr || qtau != ws->qtau) ws->structure_ready = 0;
    ws->qr = qr;
    ws->qtau = qtau;
    if ((s = prepare_structure(qr, qtau, S_full, ws)) != SUBSFM_OK) return s;
    switch (p->method) {
    case SF_PLANAR_KNOWN_NORMAL: s = known_normal_solution(An, nrm, p->known_normal, ws); break;
    case SF_PLANAR_SINGLE_B: s = single_b_solution(An, nrm, p->axis, ws); break;
    case SF_PLANAR_MULTIPLE_B: s = multiple_b_solution(An, nrm, p, st, ws); break;
    case SF_PLANAR_HYBRID: s = hybrid_solution(An, nrm, p, st, ws); break;
    case SF_PLANAR_INTERSECTION: s = intersection_solution(An, nrm, ws); break;
    default: return SUBSFM_ERR_INTERNAL;
    }
    if (s != SUBSFM_OK) return s;
    if (!sf_all_finite(ws->sol, (size_t)np) || !sf_all_finite(An, 6) || !sf_all_finite(nrm, 3) ||
        !(sf_norm3(nrm) > 0.0))
        return SUBSFM_ERR_DEGENERATE;
    sf_planar_orient_normal(nrm);
    memcpy(st->normal, nrm, sizeof nrm);
    st->have_normal = 1;
    memcpy(z, ws->sol, sizeof(double) * (size_t)np);
    memcpy(A, An, sizeof An);
    memcpy(normal, nrm, sizeof nrm);
    return SUBSFM_OK;
}
