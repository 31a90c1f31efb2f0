/* sb_general.c - the general-motion method (Algorithm 1 of paper 000, steps
 * 3a-3b) with its safeguarded refit. */
#include "smallbase/sb_driver.h"
#include <math.h>
#include <string.h>

/* Algorithm 1 steps 3a-3b with the refit: zeta from span(S), Tw by least
 * squares (the paper's T = U^-1 M^T is the same on noise-free data; least
 * squares is the best Tw for that zeta), then, from the better of this and
 * the previous iterate, refit_steps safeguarded Gauss-Newton steps. */
void sf_sb_general_layout(sf_arena *a, sb_general_area *G, int np, int n)
{
    G->zeta_new = sf_arena_doubles(a, (size_t)np);
    G->Tw_new = sf_arena_doubles(a, 3 * (size_t)n);
}

subsfm_status sf_sb_step_general(sf_sb_state *st)
{
    const int np = st->np, n = st->n;
    double *zeta_new, *Tw_new;
    double cost_new, cost_old = 0.0, cost;
    sb_general_area G;
    sf_arena a;
    subsfm_status s;
    sf_arena_sub(&a, st->persist, st->persist_doubles);
    sf_sb_general_layout(&a, &G, np, n);
    if (a.exhausted || a.overflow) return SUBSFM_ERR_INTERNAL;
    zeta_new = G.zeta_new;
    Tw_new = G.Tw_new;
    if (sf_sb_refit_only(st)) {
        /* converging: the previous iterate is the better start (the step-3a
         * candidate, not least-squares optimal, loses the comparison) */
        s = sf_sb_refit(st->zeta, NULL, st->Tw, st->Tw, &cost, SF_SB_REFIT_FREE, 3, st->opts->refit_steps,
                        st->A, st->q1, st->xs, st->ys, np, n, st->scratch, st->scratch_doubles);
        if (s != SUBSFM_OK) return s;
        return sf_sb_normalise_scale(st->zeta, st->Tw, np, n);
    }
    s = sf_sb_inverse_depths_general_from(zeta_new, st->have_estimate ? st->zeta : NULL, st->S, st->q1,
                                          st->xs, st->ys, np, st->scratch, st->scratch_doubles);
    if (s == SUBSFM_OK) s = sf_sb_fit_translations(Tw_new, zeta_new, st->A, st->q1, st->xs, st->ys, np, n, st->scratch);
    if (s != SUBSFM_OK && !st->have_estimate) return s;
    cost_new = s == SUBSFM_OK ? sf_sb_state_cost(st, zeta_new, Tw_new) : HUGE_VAL;
    if (st->have_estimate) {
        if (sf_sb_fit_translations(st->Tw, st->zeta, st->A, st->q1, st->xs, st->ys, np, n, st->scratch) == SUBSFM_OK)
            cost_old = sf_sb_state_cost(st, st->zeta, st->Tw);
        else
            cost_old = HUGE_VAL;
    }
    if (!st->have_estimate || cost_new < cost_old) {
        memcpy(st->zeta, zeta_new, sizeof(double) * np);
        memcpy(st->Tw, Tw_new, sizeof(double) * 3 * (size_t)n);
    }
    s = sf_sb_refit(st->zeta, NULL, st->Tw, st->Tw, &cost, SF_SB_REFIT_FREE, 3, st->opts->refit_steps,
                    st->A, st->q1, st->xs, st->ys, np, n, st->scratch, st->scratch_doubles);
    if (s != SUBSFM_OK) return s;
    return sf_sb_normalise_scale(st->zeta, st->Tw, np, n);
}

