/* lm_panels.c - the Schur term of the refinement engine by panels of points,
 * for problems whose every point is seen by every camera and whose panels
 * cost less than the pairs of observations (lm_schur.c, top; the planar
 * calibrated problem): S = U + mu Dc - A A^T with A_p = sum_k Jc_k^T G_k. */
#include "refine.h"
#include "lm_kernels.h"
#include <string.h>

static void zero(double *v, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) v[i] = 0.0;
}

/* Which form of the Schur term costs less when every camera sees every point
 * (n_f free cameras): the pairs, n_f (n_f + 1) / 2 products Jc_k^T N Jc_l per
 * point (2 nnz^2 + 4 nnz multiply-adds each, add_pair_block_v2), or the
 * panels' rank-3 update of the lower triangle of S (3 nc (nc + 1) / 2 per
 * point). Weights: instructions per multiply-add measured with callgrind at
 * 20 x 8 (pairs 2.3, panels 4.3, the latter with core's syrk kernel). The
 * pairs win for the calibrated (nnz 6) and projective (12) problems at every
 * size measured, the panels for the planar one (nnz 8, of which two are the
 * normal's unknowns shared by every camera). Kept with the tiled product
 * below: the calibrated 20 x 8 solve from its optimum by panels took 0.518M
 * instructions against 0.468M by pairs (U by camera and the panel's scatter
 * cost what the tiles save). */
#define LM_PAIR_INSTR_PER_MAC 2.3
#define LM_PANEL_INSTR_PER_MAC 4.3

int sf_lm_panels_cheaper(const sf_lm_problem *pb)
{
    double free_cams = 0.0, pairs, panels;
    int i, a;
    for (i = 0; i < pb->nf; ++i)
        for (a = 0; a < pb->nnz; ++a)
            if (pb->cam_index[(size_t)i * pb->nnz + a] >= 0) {
                free_cams += 1.0;
                break;
            }
    pairs = free_cams * (free_cams + 1.0) / 2.0 * (2.0 * pb->nnz * pb->nnz + 4.0 * pb->nnz);
    panels = 1.5 * (double)pb->nc * (pb->nc + 1.0);
    return LM_PANEL_INSTR_PER_MAC * panels < LM_PAIR_INSTR_PER_MAC * pairs;
}

/* ---- dense visibility: S = U + mu Dc - A A^T by panels of points ----------
 * When every camera sees every point the pairs of observations of a point
 * cover the whole reduced system, and the Schur term can be formed as in the
 * dense Schur complement (where sf_lm_panels_cheaper says so): A_p = sum_k
 * Jc_k^T G_k (nc x 3, the camera slots scattered through cam_index) for
 * SF_LM_PANEL_POINTS points side by side, and one rank-3B update S -= A A^T
 * (the rows' dot products in register tiles). Memory O(nc) for the panel;
 * U, which does not depend on the damping, was summed by camera in
 * sf_lm_normal_equations. */

/* S := U (lower triangle, gathered from the camera blocks Ub). */
void sf_lm_panel_start(const sf_lm_problem *pb, sf_lm_work *w)
{
    const int nnz = pb->nnz;
    const size_t nc = (size_t)pb->nc;
    int i, a, b;
    zero(w->S, nc * nc);
    for (i = 0; i < pb->nf; ++i) {
        const int *idx = pb->cam_index + (size_t)i * nnz;
        const double *U = w->Ub + (size_t)i * nnz * nnz;
        if (!w->free_cam[i]) continue;
        for (a = 0; a < nnz; ++a)
            for (b = 0; b < nnz; ++b)
                if (idx[a] >= 0 && idx[b] >= 0 && idx[a] >= idx[b])
                    w->S[(size_t)idx[a] + (size_t)idx[b] * nc] += U[(size_t)a * nnz + b];
    }
}

/* The panel: nc rows (one per camera unknown) of LM_PANEL_WIDTH entries,
 * point q of the chunk in entries 3q .. 3q + 2 (zeroed with the chunk). */
#define LM_PANEL_WIDTH (3 * SF_LM_PANEL_POINTS)

/* Entries 3q .. 3q + 2 of the panel's rows := A_p = sum_k Jc_k^T G_k (nc x 3);
 * the panel is zeroed with its first point. */
void sf_lm_panel_add(const sf_lm_problem *pb, sf_lm_work *w, int p, int q)
{
    const int nnz = pb->nnz;
    const sf_lm_obs *ob = pb->obs;
    double *A = w->panel + 3 * (size_t)q;
    size_t k;
    int a, c;
    if (q == 0) zero(w->panel, (size_t)pb->nc * LM_PANEL_WIDTH);
    for (k = ob->first[p]; k < ob->first[p + 1]; ++k) {
        const int *idx = pb->cam_index + (size_t)ob->cam[k] * nnz;
        const double *G = w->G + 6 * k, *j0 = w->Jc + 2 * (size_t)nnz * k, *j1 = j0 + nnz;
        if (!w->free_cam[ob->cam[k]]) continue;
        for (a = 0; a < nnz; ++a) {
            double *row;
            if (idx[a] < 0) continue;
            row = A + (size_t)idx[a] * LM_PANEL_WIDTH;
            for (c = 0; c < 3; ++c) row[c] += j0[a] * G[c] + j1[a] * G[3 + c];
        }
    }
}

/* d[r][c] = (row i + r of P) . (row j + c of P) over the first K (even)
 * entries, r < 4, c < 2, for a 4 x 2 tile of S (rows past the panel's read
 * row i or j instead; their results are not used). The even and the odd
 * entries are summed apart and added at the end, in two-lane vectors or in
 * the same order in scalars (the same bits). */
SF_KERNEL void panel_tile(double d[4][2], const double *P, int i, int ni, int j, int nj, int K)
{
    const double *x0 = P + (size_t)i * LM_PANEL_WIDTH, *y0 = P + (size_t)j * LM_PANEL_WIDTH;
    const double *x1 = ni > 1 ? x0 + LM_PANEL_WIDTH : x0, *x2 = ni > 2 ? x0 + 2 * LM_PANEL_WIDTH : x0;
    const double *x3 = ni > 3 ? x0 + 3 * LM_PANEL_WIDTH : x0, *y1 = nj > 1 ? y0 + LM_PANEL_WIDTH : y0;
    int k;
#ifdef SF_HAVE_V2
    sf_v2 a00 = { 0.0, 0.0 }, a01 = a00, a10 = a00, a11 = a00, a20 = a00, a21 = a00, a30 = a00, a31 = a00;
    double e[2];
    for (k = 0; k < K; k += 2) {
        const sf_v2 v0 = load2(y0 + k), v1 = load2(y1 + k);
        sf_v2 u = load2(x0 + k);
        a00 += u * v0;
        a01 += u * v1;
        u = load2(x1 + k);
        a10 += u * v0;
        a11 += u * v1;
        u = load2(x2 + k);
        a20 += u * v0;
        a21 += u * v1;
        u = load2(x3 + k);
        a30 += u * v0;
        a31 += u * v1;
    }
#define SF_TILE_SUM(r, c) (store2(e, a##r##c), d[r][c] = e[0] + e[1])
    SF_TILE_SUM(0, 0); SF_TILE_SUM(0, 1); SF_TILE_SUM(1, 0); SF_TILE_SUM(1, 1);
    SF_TILE_SUM(2, 0); SF_TILE_SUM(2, 1); SF_TILE_SUM(3, 0); SF_TILE_SUM(3, 1);
#undef SF_TILE_SUM
#else
    const double *x[4], *y[2];
    double e[4][2][2];
    int r, c, h;
    x[0] = x0; x[1] = x1; x[2] = x2; x[3] = x3; y[0] = y0; y[1] = y1;
    for (r = 0; r < 4; ++r)
        for (c = 0; c < 2; ++c) e[r][c][0] = e[r][c][1] = 0.0;
    for (k = 0; k < K; k += 2)
        for (r = 0; r < 4; ++r)
            for (c = 0; c < 2; ++c)
                for (h = 0; h < 2; ++h) e[r][c][h] += x[r][k + h] * y[c][k + h];
    for (r = 0; r < 4; ++r)
        for (c = 0; c < 2; ++c) d[r][c] = e[r][c][0] + e[r][c][1];
#endif
}

/* S -= P P^T on the lower triangle of S (column-major, nc x nc) for the
 * panel P of a chunk of points (its first K entries, K even): the dot
 * products of its rows, in 4 x 2 tiles (2 nc^2 (K / 2) / 2 two-lane
 * multiply-adds, about 1.5 instructions each). */
static void subtract_panel_gram(double *S, const double *P, int nc, int K)
{
    int i, j, r, c;
    for (j = 0; j < nc; j += 2) {
        const int nj = j + 1 < nc ? 2 : 1;
        for (i = j; i < nc; i += 4) {
            const int ni = nc - i < 4 ? nc - i : 4;
            double d[4][2];
            double *s0 = S + (size_t)i + (size_t)j * (size_t)nc, *s1 = s0 + nc;
            panel_tile(d, P, i, ni, j, nj, K);
            if (ni == 4 && nj == 2 && i >= j + 2) { /* a whole tile below the diagonal */
                for (r = 0; r < 4; ++r) {
                    s0[r] -= d[r][0];
                    s1[r] -= d[r][1];
                }
                continue;
            }
            for (c = 0; c < nj; ++c)
                for (r = 0; r < ni; ++r)
                    if (i + r >= j + c) s0[(size_t)r + (size_t)c * (size_t)nc] -= d[r][c];
        }
    }
}

void sf_lm_panel_subtract(const sf_lm_problem *pb, sf_lm_work *w, int q)
{
    subtract_panel_gram(w->S, w->panel, pb->nc, 3 * q + (q & 1)); /* an odd 3q: one zero entry more */
}
