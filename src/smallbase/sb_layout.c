/* sb_layout.c - the one layout of the small-baseline workspace: the size
 * query (subsfm_sb_workspace_size) and the solve both call sf_sb_layout, so
 * they cannot disagree (STYLE.md, Memory). */
#include "smallbase/sb_driver.h"
#include "smallbase/sb_select.h"
#include "smallbase/sb_tracks.h"
#include <stddef.h>

static size_t max_size(size_t a, size_t b) { return a > b ? a : b; }

/* Doubles of an area a layout function measures (its pads and, under ASan,
 * redzones included). */
static size_t measured_doubles(const sf_arena *a)
{
    return a->overflow ? SIZE_MAX : (a->used + sizeof(double) - 1) / sizeof(double);
}

/* Doubles of a method's typed persistent area: the linear methods' (linear = 1)
 * or the general method's, measured by its layout function. */
static size_t persist_area_doubles(int np, int n, int linear)
{
    sf_arena a;
    sb_linear_area L;
    sb_general_area G;
    sf_arena_measure(&a);
    if (linear) sf_sb_linear_layout(&a, &L, np, n);
    else sf_sb_general_layout(&a, &G, np, n);
    return measured_doubles(&a);
}

/* method_opt, motion_opt: the options'. The planar part (dense) is sized only
 * when a planar method can run (planar_possible), for the methods it can
 * select: HYBRID (what AUTO uses for planar motion) and method_opt. */
static subsfm_status scratch_need(int np, int nf, int method_opt, int motion_opt, int nb, size_t *scratch,
                                  size_t *persist)
{
    const int planar = sf_sb_planar_possible(motion_opt, method_opt, np);
    const int n = nf - 1, m = 2 * np;
    size_t need = 0, t = 0, pl_s = 0, pl_p = 0;
    int r, ov = 0;
    subsfm_status st = sf_sb_annihilator_lwork(np, &t);
    if (st != SUBSFM_OK) return st;
    need = t;
    st = sf_sb_factor_lwork(np, n, &t);
    if (st != SUBSFM_OK) return st;
    need = max_size(need, sf_size_add(t, sf_size_mul((size_t)m, (size_t)n, &ov), &ov));
    st = sf_sb_depth_scratch(np, 3, &t);
    if (st != SUBSFM_OK) return st;
    need = max_size(need, t);
    st = sf_sb_direction_scratch(np, &t);
    if (st != SUBSFM_OK) return st;
    need = max_size(need, t);
    st = sf_sb_refit_scratch(np, n, SF_SB_REFIT_FREE, 3, &t);
    if (st != SUBSFM_OK) return st;
    need = max_size(need, t);
    for (r = 1; r <= (planar ? 2 : 1); ++r) { /* rank-1 (linear) and rank-2 (planar) bases */
        st = sf_sb_refit_scratch(np, n, SF_SB_REFIT_BASIS, r, &t);
        if (st != SUBSFM_OK) return st;
        need = max_size(need, t);
    }
    need = max_size(need, (size_t)6 * np + 3 * (size_t)n);
    for (r = SUBSFM_SB_METHOD_SINGLE_B; r <= SUBSFM_SB_METHOD_HYBRID; ++r) {
        size_t a = 0, b = 0;
        if (!planar || (r != method_opt && !(r == SUBSFM_SB_METHOD_HYBRID && method_opt == SUBSFM_SB_METHOD_AUTO)))
            continue;
        st = sf_sb_planar_sizes(r, np, nf, nb, &a, &b);
        if (st != SUBSFM_OK) return st;
        pl_s = max_size(pl_s, a);
        pl_p = max_size(pl_p, b);
    }
    if (ov) return SUBSFM_ERR_SIZE_OVERFLOW;
    *scratch = max_size(need, pl_s);
    /* persist: the larger of the methods' typed areas (their layouts) */
    *persist = max_size(pl_p, max_size(persist_area_doubles(np, n, 1), persist_area_doubles(np, n, 0)));
    return SUBSFM_OK;
}

subsfm_status sf_sb_layout(sf_arena *a, sb_work *w, int np, int nf, int method_opt, int motion_opt, int nb)
{
    const size_t n = (size_t)nf - 1, m = (size_t)2 * np;
    const size_t kmin = m < n ? m : n;
    int *ov = &a->overflow; /* products of counts can exceed a 32-bit size_t */
    subsfm_status st = scratch_need(np, nf, method_opt, motion_opt, nb, &w->scratch_doubles, &w->persist_doubles);
    if (st != SUBSFM_OK) return st;
    w->xs = sf_arena_doubles(a, np);
    w->ys = sf_arena_doubles(a, np);
    w->qr = sf_arena_doubles(a, 3 * m);
    w->qtau = sf_arena_doubles(a, 3);
    w->q1 = sf_arena_doubles(a, 3 * m);
    w->R = sf_arena_doubles(a, 9 * (size_t)nf);
    w->R_prev = sf_arena_doubles(a, 9 * (size_t)nf);
    w->D = sf_arena_doubles(a, sf_size_mul(m, n, ov));
    w->A = sf_arena_doubles(a, sf_size_mul(m, n, ov));
    w->S = sf_arena_doubles(a, sf_size_mul(m, kmin, ov));
    w->s = sf_arena_doubles(a, n > 3 ? n : 3);
    w->Vt = sf_arena_doubles(a, sf_size_mul(kmin, n, ov));
    w->x = sf_arena_doubles(a, (size_t)np + 3 * n);
    w->x_prev = sf_arena_doubles(a, (size_t)np + 3 * n);
    w->zeta = w->x;
    w->T = w->x != NULL ? w->x + np : NULL;
    w->zeta_prev = w->x_prev;
    w->T_prev = w->x_prev != NULL ? w->x_prev + np : NULL;
    w->Tw = sf_arena_doubles(a, 3 * n);
    w->ray_weight = sf_arena_doubles(a, sf_size_mul((size_t)nf, (size_t)np, ov));
    w->saved_R = sf_arena_doubles(a, 9 * (size_t)nf);
    w->saved_T = sf_arena_doubles(a, 3 * n);
    w->saved_zeta = sf_arena_doubles(a, np);
    st = sf_anderson_layout(a, &w->an, SB_DEPTH, (size_t)np + 3 * n, SF_ANDERSON_NORMAL);
    if (st != SUBSFM_OK) return st;
    w->persist = sf_arena_doubles(a, w->persist_doubles);
    w->scratch = sf_arena_doubles(a, w->scratch_doubles);
    w->order = sf_arena_ints(a, np);
    return SUBSFM_OK;
}

subsfm_status sf_sb_measure(size_t *bytes, int np, int nf, int method_opt, int motion_opt, int nb)
{
    sf_arena a;
    sb_work w;
    subsfm_status st;
    sf_arena_measure(&a);
    st = sf_sb_layout(&a, &w, np, nf, method_opt, motion_opt, nb);
    if (st != SUBSFM_OK) return st;
    *bytes = sf_arena_total(&a);
    return *bytes == SIZE_MAX ? SUBSFM_ERR_SIZE_OVERFLOW : SUBSFM_OK;
}

/* The size queries of the layers of subsfm_sb_solve (sb_solve.c), each
 * calling only those below it. */
static subsfm_status adopt_and_check(subsfm_sb_options *o, const subsfm_sb_options *opts, int nf, int np)
{
    subsfm_status st = sf_sb_adopt_options(o, opts);
    if (st != SUBSFM_OK) return st;
    st = sf_sb_check_options(o);
    if (st != SUBSFM_OK) return st;
    return sf_sb_check_sizes(nf, np, o);
}

subsfm_status sf_sb_paper_workspace_size(size_t *bytes, int nf, int np, const subsfm_sb_options *opts)
{
    subsfm_sb_options o;
    subsfm_status st = adopt_and_check(&o, opts, nf, np);
    if (st != SUBSFM_OK) return st;
    return sf_sb_measure(bytes, np, nf, o.method, o.motion, o.multiple_b_count);
}

subsfm_status sf_sb_complete_workspace_size(size_t *bytes, int nf, int np, const subsfm_sb_options *opts)
{
    subsfm_sb_options o;
    subsfm_status st = adopt_and_check(&o, opts, nf, np);
    if (st != SUBSFM_OK) return st;
    if (sf_sb_pipeline_applies_to(&o, np)) return sf_sb_pipeline_workspace(bytes, nf, np, &o);
    return sf_sb_measure(bytes, np, nf, o.method, o.motion, o.multiple_b_count);
}

subsfm_status subsfm_sb_workspace_size(size_t *bytes, int nf, int np, const subsfm_sb_options *opts)
{
    subsfm_sb_options o;
    subsfm_status st;
    if (bytes == NULL) return SUBSFM_ERR_NULL_POINTER;
    st = adopt_and_check(&o, opts, nf, np);
    if (st != SUBSFM_OK) return st;
    if (o.robust == SUBSFM_SB_ROBUST_ALWAYS ||
        (o.robust == SUBSFM_SB_ROBUST_AUTO && sf_sb_pipeline_applies_to(&o, np))) /* sb_tracks.c */
        return subsfm_sb_visible_workspace_size(bytes, nf, np, &o);
    return sf_sb_complete_workspace_size(bytes, nf, np, &o);
}
