/* sb_linear.c - the linear-motion methods: LINEAR (rank 1, the direction of
 * the leading singular vector, depths above the far floor, the rank-1 refit)
 * and LINEAR_MOTION (the paper's baseline [7], section 4 item 1), and the
 * translation direction of one flow field with its refinement ([7]). */
#include "smallbase/sb_driver.h"
#include "smallbase/sb_refit.h"
#include "core/linalg.h"
#include <math.h>
#include <string.h>

/* The linear step bounds the inverse depths (below) once the iterates change
 * by less than this: before, the rotations still carry errors of order tau
 * and the first estimates put points on the wrong side of zero that the next
 * iterations bring back (measured: bounding from the first iteration pinned
 * half the points of some 1.5 px scenes at the floor and ended 150 degrees
 * off). */
#define SB_BOUND_CHANGE 1e-2

/* zeta := max(zeta, floor), floor = SF_SB_FAR_RATIO mean(zeta): the bound of
 * the linear-motion estimates (a point near the focus of expansion has too
 * little parallax for the sign of its inverse depth to survive the noise).
 * SUBSFM_ERR_DEGENERATE when mean(zeta) is not positive. */
static subsfm_status floor_inverse_depths(double *zeta, int np)
{
    double floor = 0.0;
    int p;
    for (p = 0; p < np; ++p) floor += zeta[p];
    floor *= SF_SB_FAR_RATIO / np;
    if (!(floor > 0.0) || !isfinite(floor)) return SUBSFM_ERR_DEGENERATE;
    for (p = 0; p < np; ++p)
        if (!(zeta[p] >= floor)) zeta[p] = floor;
    return SUBSFM_OK;
}

/* The rank-1 translations nearest to Tw (3 x n): t (unit, in/out: the
 * start of the power iteration on Tw Tw^T, e.g. the previous direction) and
 * m = Tw^T t. Comparing the method's estimate with t m^T of the previous
 * step instead of the iterate the driver kept made period-3 cycles (the
 * kept iterate lost to the estimate every third iteration). */
static void rank_one_translations(double t[3], double *m, const double *Tw, int n)
{
    double G[9] = { 0 }, v[3], nv;
    int k, a, b, it;
    for (k = 0; k < n; ++k)
        for (a = 0; a < 3; ++a)
            for (b = 0; b < 3; ++b) G[a + 3 * b] += Tw[3 * k + a] * Tw[3 * k + b];
    if (!(sf_norm3(t) > 0.0)) t[0] = t[1] = t[2] = 1.0;
    for (it = 0; it < 50; ++it) {
        double d = 0.0;
        sf_mat3_apply(v, G, t);
        nv = sf_norm3(v);
        if (!(nv > 0.0) || !isfinite(nv)) break;
        for (a = 0; a < 3; ++a) {
            v[a] /= nv;
            d += (v[a] - t[a]) * (v[a] - t[a]);
            t[a] = v[a];
        }
        if (d < 1e-30) break;
    }
    nv = sf_norm3(t);
    for (a = 0; a < 3; ++a) t[a] /= nv;
    for (k = 0; k < n; ++k) m[k] = Tw[3 * k] * t[0] + Tw[3 * k + 1] * t[1] + Tw[3 * k + 2] * t[2];
}

/* Direction of the leading singular vector as a flow field, depths for it
 * (held above the far floor), magnitudes m by least squares; then the rank-1
 * refit over inverse depths above the floor (sf_sb_refit_floor). The basis t
 * and magnitudes m persist so that the next iteration can start from them. */
void sf_sb_linear_layout(sf_arena *a, sb_linear_area *L, int np, int n)
{
    L->p = (sb_linear_persist *)sf_arena_bytes(a, 1, sizeof(sb_linear_persist));
    L->m = sf_arena_doubles(a, (size_t)n);
    L->zeta_new = sf_arena_doubles(a, (size_t)np);
    L->m_new = sf_arena_doubles(a, (size_t)n);
    L->Tw_new = sf_arena_doubles(a, 3 * (size_t)n);
    L->f = sf_arena_doubles(a, 2 * (size_t)np);
}

/* The persistent area of a linear step, or NULL when it does not fit. */
static int linear_area(sb_linear_area *L, const sf_sb_state *st)
{
    sf_arena a;
    sf_arena_sub(&a, st->persist, st->persist_doubles);
    sf_sb_linear_layout(&a, L, st->np, st->n);
    return !(a.exhausted || a.overflow);
}

subsfm_status sf_sb_step_linear(sf_sb_state *st)
{
    const int np = st->np, n = st->n;
    const size_t m2 = (size_t)2 * np;
    double *tp, *mp;
    double t[3], c, *zeta_new, *m_new, *Tw_new, *f, cost, cost_old = HUGE_VAL, cost_new;
    int k, p, bounded;
    sb_linear_area L;
    subsfm_status s;
    if (!linear_area(&L, st)) return SUBSFM_ERR_INTERNAL;
    tp = L.p->t;
    mp = L.m;
    zeta_new = L.zeta_new;
    m_new = L.m_new;
    Tw_new = L.Tw_new;
    f = L.f;
    /* the bound, once on, stays on for the solve (switching it back and forth
     * made 3-cycles) */
    if (st->have_estimate && st->last_change < SB_BOUND_CHANGE) L.p->bounded = 1;
    bounded = L.p->bounded;
    s = sf_sb_flow_translation_direction(t, st->S, st->xs, st->ys, np, st->scratch,
                                         st->scratch_doubles);
    if (s == SUBSFM_OK)
        s = sf_sb_inverse_depths_given_directions(zeta_new, &c, t, 1, st->S, st->q1, st->xs, st->ys, np,
                                                  st->scratch,
                                                  st->scratch_doubles);
    if (s == SUBSFM_OK && bounded) s = floor_inverse_depths(zeta_new, np);
    if (s == SUBSFM_OK) {
        double ff = 0.0;
        for (p = 0; p < np; ++p) {
            f[p] = zeta_new[p] * (t[2] * st->xs[p] - t[0]);
            f[np + p] = zeta_new[p] * (t[2] * st->ys[p] - t[1]);
        }
        sf_sb_project_rotation_out(f, 1, st->q1, np);
        for (p = 0; p < (int)m2; ++p) ff += f[p] * f[p];
        if (!(ff > 0.0)) s = SUBSFM_ERR_DEGENERATE;
        for (k = 0; k < n && s == SUBSFM_OK; ++k) {
            double acc = 0.0;
            for (p = 0; p < (int)m2; ++p) acc += f[p] * st->A[(size_t)k * m2 + p];
            m_new[k] = acc / ff;
            for (p = 0; p < 3; ++p) Tw_new[3 * k + p] = t[p] * m_new[k];
        }
    }
    if (s != SUBSFM_OK && !st->have_estimate) return s;
    cost_new = s == SUBSFM_OK ? sf_sb_state_cost(st, zeta_new, Tw_new) : HUGE_VAL;
    if (st->have_estimate) {
        /* the previous iterate as the driver holds it (Anderson mixing and the
         * halving safeguard act on Tw, not on the persistent t, m) */
        rank_one_translations(tp, mp, st->Tw, n);
        for (k = 0; k < n; ++k)
            for (p = 0; p < 3; ++p) st->Tw[3 * k + p] = tp[p] * mp[k];
        cost_old = sf_sb_state_cost(st, st->zeta, st->Tw);
    }
    if (!st->have_estimate || cost_new < cost_old) {
        memcpy(st->zeta, zeta_new, sizeof(double) * np);
        memcpy(tp, t, sizeof t);
        memcpy(mp, m_new, sizeof(double) * n);
    }
    if (bounded)
        s = sf_sb_refit_floor(st->zeta, tp, mp, st->Tw, &cost, 1, st->opts->refit_steps, SF_SB_FAR_RATIO,
                              st->A, st->q1, st->xs, st->ys, np, n, st->scratch, st->scratch_doubles);
    else
        s = sf_sb_refit(st->zeta, tp, mp, st->Tw, &cost, SF_SB_REFIT_BASIS, 1, st->opts->refit_steps, st->A,
                        st->q1, st->xs, st->ys, np, n, st->scratch, st->scratch_doubles);
    if (s != SUBSFM_OK) return s;
    {
        /* keep |t| = 1 in the persistent basis */
        double nt = sf_norm3(tp);
        if (!(nt > 0.0)) return SUBSFM_ERR_DEGENERATE;
        for (p = 0; p < 3; ++p) tp[p] /= nt;
        for (k = 0; k < n; ++k) mp[k] *= nt;
    }
    {
        /* the cost is the same for (-zeta, -Tw): the unbounded refit can end
         * with mean(zeta) < 0 (measured: 9 of 1000 scenes at tau 0.1-0.2, 2 px,
         * in the first iteration, then SUBSFM_ERR_DEGENERATE); the sign is the
         * one of a positive mean, as for the linear estimate */
        double sum = 0.0;
        for (p = 0; p < np; ++p) sum += st->zeta[p];
        if (sum < 0.0) {
            for (p = 0; p < np; ++p) st->zeta[p] = -st->zeta[p];
            for (k = 0; k < 3 * n; ++k) st->Tw[k] = -st->Tw[k];
        }
    }
    s = sf_sb_normalise_scale(st->zeta, st->Tw, np, n);
    if (s == SUBSFM_OK) /* m follows the normalised Tw = t m^T */
        for (k = 0; k < n; ++k) mp[k] = st->Tw[3 * k] * tp[0] + st->Tw[3 * k + 1] * tp[1] + st->Tw[3 * k + 2] * tp[2];
    return s;
}

/* The paper's linear motion algorithm ([7]; section 4 item 1), on the leading
 * `rank` singular vectors: a translation direction per singular vector (the
 * linear estimate of [3], then refined "by minimizing appropriate error
 * functions": sf_sb_refine_flow_direction), the depths from all of them at
 * once, the magnitudes by least squares. */
subsfm_status sf_sb_step_linear_motion(sf_sb_state *st)
{
    const int np = st->np, n = st->n, k = st->rank < st->kmin ? st->rank : st->kmin;
    double t[9], c[3];
    int j, col, a;
    sb_linear_area L;
    subsfm_status s;
    if (!linear_area(&L, st)) return SUBSFM_ERR_INTERNAL;
    for (j = 0; j < k; ++j) {
        s = sf_sb_flow_translation_direction(t + 3 * j, st->S + (size_t)j * 2 * np, st->xs, st->ys, np,
                                             st->scratch, st->scratch_doubles);
        if (s == SUBSFM_OK)
            s = sf_sb_refine_flow_direction(t + 3 * j, st->S + (size_t)j * 2 * np, st->q1, st->xs, st->ys, np,
                                            st->scratch, st->scratch_doubles);
        if (s != SUBSFM_OK) return s;
    }
    s = sf_sb_inverse_depths_given_directions(st->zeta, c, t, k, st->S, st->q1, st->xs, st->ys, np,
                                              st->scratch, st->scratch_doubles);
    if (s != SUBSFM_OK) return s;
    /* the far-point bound of the linear step (step_linear), on from the first
     * iteration that changes by less than SB_BOUND_CHANGE to the end */
    if (st->have_estimate && st->last_change < SB_BOUND_CHANGE) L.p->bounded = 1;
    if (L.p->bounded) {
        s = floor_inverse_depths(st->zeta, np);
        if (s != SUBSFM_OK) return s;
    }
    /* The magnitudes: Tw = [t_1 .. t_k] M with M (k x n) minimising
     * ||A - P Phi(zeta) Tw|| = ||A - F M||, F = [P B(t_j) zeta]_j (2np x k).
     * From the factors instead (A ~ sum_j s_j u_j v_j^T with P B(t_j) zeta =
     * c_j u_j: M_j = (s_j / c_j) v_j^T) a direction whose singular vector is
     * mostly noise has c_j near 0 and a magnitude that explodes (measured:
     * most of the 41 failures per 1000 at tau 0.1-0.2, 2 px, planar, Table 2's
     * scenes); the least squares is the same on noise-free data. */
    {
        const size_t m2 = (size_t)2 * np;
        double *F, G[9], *Mk;
        sf_arena sa; /* F (2np x k), M (k x n) in the scratch */
        sf_arena_sub(&sa, st->scratch, st->scratch_doubles);
        F = sf_arena_doubles(&sa, m2 * k);
        Mk = sf_arena_doubles(&sa, (size_t)k * n);
        if (sa.exhausted || sa.overflow) return SUBSFM_ERR_INTERNAL;
        (void)c;
        for (j = 0; j < k; ++j) {
            const double *tj = t + 3 * j;
            double *f = F + m2 * j;
            for (a = 0; a < np; ++a) {
                f[a] = st->zeta[a] * (tj[2] * st->xs[a] - tj[0]);
                f[np + a] = st->zeta[a] * (tj[2] * st->ys[a] - tj[1]);
            }
            sf_sb_project_rotation_out(f, 1, st->q1, np);
        }
        for (j = 0; j < k; ++j) {
            for (a = 0; a < k; ++a) G[j + k * a] = sf_dot(F + m2 * j, F + m2 * a, m2);
            for (col = 0; col < n; ++col) Mk[j + (size_t)k * col] = sf_dot(F + m2 * j, st->A + m2 * col, m2);
        }
        s = sf_cholesky(k, G, k);
        if (s == SUBSFM_OK) s = sf_cholesky_solve(k, n, G, k, Mk, k);
        if (s != SUBSFM_OK) return s == SUBSFM_ERR_RANK_DEFICIENT ? SUBSFM_ERR_DEGENERATE : s;
        memset(st->Tw, 0, sizeof(double) * 3 * (size_t)n);
        for (j = 0; j < k; ++j)
            for (col = 0; col < n; ++col)
                for (a = 0; a < 3; ++a) st->Tw[3 * col + a] += t[3 * j + a] * Mk[j + (size_t)k * col];
    }
    return sf_sb_normalise_scale(st->zeta, st->Tw, np, n);
}

/* ---- Translation direction of one flow field -------------------------------------------- */

subsfm_status sf_sb_direction_scratch(int np, size_t *doubles)
{
    size_t lwork = 0;
    subsfm_status st = sf_svd_lwork('N', 'A', np, 9, &lwork);
    if (st != SUBSFM_OK) return st;
    *doubles = (size_t)9 * np + 81 + 9 + lwork;
    return SUBSFM_OK;
}

subsfm_status sf_sb_flow_translation_direction(double t[3], const double *g, const double *xs,
                                               const double *ys, int np, double *scratch,
                                               size_t scratch_doubles)
{
    /* A flow f = zeta (t_z x - t) + omega x x - (omega x x)_z x satisfies
     * t . (x x f) = x^T [(t . omega) I - sym(t omega^T)] x: linear in t and the
     * symmetric s (the continuous epipolar constraint). */
    double *Mx = scratch, *vt = Mx + (size_t)9 * np, *sv = vt + 81, *work = sv + 9;
    size_t need = 0, lwork;
    double nt;
    int p, a;
    subsfm_status st = sf_sb_direction_scratch(np, &need);
    if (st != SUBSFM_OK) return st;
    if (scratch_doubles < need) return SUBSFM_ERR_INTERNAL;
    lwork = scratch_doubles - ((size_t)9 * np + 90);
    for (p = 0; p < np; ++p) {
        double x = xs[p], y = ys[p], fx = g[p], fy = g[np + p];
        double row[9] = { -fy, fx, x * fy - y * fx, -x * x, -y * y, -1.0, -2.0 * x * y, -2.0 * x, -2.0 * y };
        for (a = 0; a < 9; ++a) Mx[p + (size_t)a * np] = row[a];
    }
    st = sf_svd('N', 'A', np, 9, Mx, np, sv, NULL, 1, vt, 9, work, lwork);
    if (st != SUBSFM_OK) return st;
    for (a = 0; a < 3; ++a) t[a] = vt[8 + 9 * a];
    nt = sf_norm3(t);
    if (!(nt > 1e-12)) return SUBSFM_ERR_DEGENERATE;
    for (a = 0; a < 3; ++a) t[a] /= nt;
    return SUBSFM_OK;
}

/* ---- Refinement of the direction of one flow field ([7]) --------------------------------- */

/* The error of direction t for the flow field g (2np): with depths and the
 * rotation free, g_p = zeta_p b_p(t) + (Q1 w)_p + noise, b_p(t) = (t_z x_p - t_x,
 * t_z y_p - t_y); zeta_p eliminated per point leaves the component of
 * g_p - (Q1 w)_p along the normal n_p of b_p, w eliminated by least squares
 * (3x3). r (np) receives those components; returns |r|^2 (HUGE_VAL when the
 * rotation is not fixed). work: 4 np doubles. A point at the focus of
 * expansion of t (b_p = 0) fits any flow: its component is 0. */
static double direction_error(double *r, const double t[3], const double *g, const double *q1,
                              const double *xs, const double *ys, int np, double *work)
{
    const size_t m = (size_t)2 * np;
    double *A = work, N[9] = { 0 }, w[3] = { 0 }, e = 0.0;
    int p, a, b;
    for (p = 0; p < np; ++p) {
        double bx = t[2] * xs[p] - t[0], by = t[2] * ys[p] - t[1], nb = sqrt(bx * bx + by * by);
        double nx = nb > 0.0 ? -by / nb : 0.0, ny = nb > 0.0 ? bx / nb : 0.0;
        r[p] = nx * g[p] + ny * g[np + p];
        for (a = 0; a < 3; ++a) A[p + (size_t)a * np] = nx * q1[p + a * m] + ny * q1[np + p + a * m];
    }
    for (a = 0; a < 3; ++a) {
        for (b = 0; b < 3; ++b) N[a + 3 * b] = sf_dot(A + (size_t)a * np, A + (size_t)b * np, np);
        w[a] = sf_dot(A + (size_t)a * np, r, np);
    }
    if (!sf_sb_solve_spd3(N, w, 1)) return HUGE_VAL;
    for (p = 0; p < np; ++p) {
        r[p] -= A[p] * w[0] + A[p + np] * w[1] + A[p + 2 * (size_t)np] * w[2];
        e += r[p] * r[p];
    }
    return e;
}

/* t on the unit sphere moved by (da, db) along the orthonormal e1, e2. */
static void direction_moved(double out[3], const double t[3], const double e1[3], const double e2[3],
                            double da, double db)
{
    double n;
    int a;
    for (a = 0; a < 3; ++a) out[a] = t[a] + da * e1[a] + db * e2[a];
    n = sf_norm3(out);
    for (a = 0; a < 3; ++a) out[a] /= n;
}

subsfm_status sf_sb_refine_flow_direction(double t[3], const double *g, const double *q1, const double *xs,
                                          const double *ys, int np, double *scratch, size_t scratch_doubles)
{
    double *r = scratch, *r1 = r + np, *r2 = r1 + np, *work = r2 + np;
    double E, lambda = 1e-3;
    int it, a;
    if (scratch_doubles < (size_t)7 * np) return SUBSFM_ERR_INTERNAL;
    E = direction_error(r, t, g, q1, xs, ys, np, work);
    if (!isfinite(E)) return SUBSFM_OK; /* nothing to refine: keep the linear estimate */
    for (it = 0; it < 30 && E > 0.0; ++it) {
        /* Levenberg-Marquardt on the 2 tangent coordinates, forward differences */
        const double h = 1e-7;
        double e1[3], e2[3], tn[3], J11 = 0.0, J12 = 0.0, J22 = 0.0, g1 = 0.0, g2 = 0.0, En = HUGE_VAL;
        int p, tries;
        /* e1: the axis least aligned with t, made orthogonal; e2 = t x e1 */
        a = fabs(t[0]) <= fabs(t[1]) && fabs(t[0]) <= fabs(t[2]) ? 0 : fabs(t[1]) <= fabs(t[2]) ? 1 : 2;
        e1[0] = e1[1] = e1[2] = 0.0;
        e1[a] = 1.0;
        {
            double d = sf_dot(e1, t, 3), n;
            for (p = 0; p < 3; ++p) e1[p] -= d * t[p];
            n = sf_norm3(e1);
            for (p = 0; p < 3; ++p) e1[p] /= n;
        }
        e2[0] = t[1] * e1[2] - t[2] * e1[1];
        e2[1] = t[2] * e1[0] - t[0] * e1[2];
        e2[2] = t[0] * e1[1] - t[1] * e1[0];
        direction_moved(tn, t, e1, e2, h, 0.0);
        if (!isfinite(direction_error(r1, tn, g, q1, xs, ys, np, work))) break;
        direction_moved(tn, t, e1, e2, 0.0, h);
        if (!isfinite(direction_error(r2, tn, g, q1, xs, ys, np, work))) break;
        for (p = 0; p < np; ++p) {
            double j1 = (r1[p] - r[p]) / h, j2 = (r2[p] - r[p]) / h;
            J11 += j1 * j1;
            J12 += j1 * j2;
            J22 += j2 * j2;
            g1 -= j1 * r[p];
            g2 -= j2 * r[p];
        }
        for (tries = 0; tries < 8; ++tries) {
            double a11 = J11 * (1.0 + lambda), a22 = J22 * (1.0 + lambda), det = a11 * a22 - J12 * J12;
            double da, db;
            if (!(det > 0.0)) { lambda *= 10.0; continue; }
            da = (a22 * g1 - J12 * g2) / det;
            db = (a11 * g2 - J12 * g1) / det;
            direction_moved(tn, t, e1, e2, da, db);
            En = direction_error(r1, tn, g, q1, xs, ys, np, work);
            if (En < E) break;
            lambda *= 10.0;
        }
        if (!(En < E)) break;
        {
            const double gain = E - En;
            memcpy(t, tn, sizeof(double) * 3);
            memcpy(r, r1, sizeof(double) * np);
            E = En;
            lambda = fmax(lambda * 0.1, 1e-12);
            if (gain <= 1e-12 * En) break;
        }
    }
    return SUBSFM_OK;
}
