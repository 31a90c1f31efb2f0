/* sb_scene_util.h - the paper-000 Table 1 scene of 20 points x 8 frames and the
 * solved-window record that both small-baseline Check suites (test_smallbase.c,
 * test_smallbase_planar.c) use. Header-only; include after testutil.h. */
#ifndef SUBSFM_SB_SCENE_UTIL_H
#define SUBSFM_SB_SCENE_UTIL_H

#include "testutil.h"

#define NP 20
#define NF 8

typedef struct scene {
    double x[NF * NP * 2], R[NF * 9], T[NF * 3], Z[NP], normal[3], tau;
} scene;

/* A Table 1 scene (subsfm_sb_scene_generate with NP points and NF frames). */
static void make_scene(scene *s, int motion, double tau_min, double tau_max, double noise_px,
                       uint64_t seed)
{
    subsfm_sb_scene_options so;
    subsfm_sb_scene_options_init(&so);
    so.np = NP;
    so.nf = NF;
    so.motion = motion;
    so.tau_min = tau_min;
    so.tau_max = tau_max;
    so.noise_px = noise_px;
    so.seed = seed;
    ck_assert_int_eq(subsfm_sb_scene_generate(s->x, s->R, s->T, s->Z, s->normal, &s->tau, &so), SUBSFM_OK);
}

/* What one subsfm_sb_solve returned. */
typedef struct solved {
    double R[NF * 9], T[NF * 3], Z[NP];
    subsfm_sb_report rep;
    int status;
} solved;

#endif
