/* planar.c - PLACEHOLDER for the planar methods of paper 000 section 3
 * (single-b, multiple-b, intersection, hybrid; issue 4). The `planar` helper
 * owns this file and replaces it: the interface is sf_sb_planar_sizes() and
 * sf_sb_planar_step() in sb_internal.h. Until then every planar method
 * reports SUBSFM_ERR_BAD_OPTION ("not built"), never a silent answer, and
 * the driver solves detected planar motion with the linear-motion method. */
#include "smallbase/sb_internal.h"

subsfm_status sf_sb_planar_sizes(int method, int np, int nf, size_t *scratch_doubles,
                                 size_t *persist_doubles)
{
    (void)method;
    (void)np;
    (void)nf;
    /* zero scratch: the driver reads this as "the planar methods are not built" */
    *scratch_doubles = 0;
    *persist_doubles = 0;
    return SUBSFM_OK;
}

subsfm_status sf_sb_planar_step(int method, sf_sb_state *st)
{
    (void)method;
    (void)st;
    return SUBSFM_ERR_BAD_OPTION;
}
